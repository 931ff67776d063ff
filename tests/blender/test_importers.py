"""FBX and glTF in, as users have them: files written by Blender's own exporters from a
Mixamo-like character (bones named ``mixamorig:*``, the object rotated 90 degrees about X and
scaled 0.01, its armature space Y-up), imported with addon.blender.importers and checked
against Blender's evaluation of the original."""
import math

import numpy as np
import pytest

from tests.builders import animate_randomly, blender_pose_matrices, edit_armature, humanoid_bones, run_edit

FRAMES = np.arange(1, 31)


def mixamo_like(bpy):
    """The humanoid renamed ``mixamorig:*``, Y-up inside a 90-degree X rotation and 0.01 scale, 30 fps."""
    from mathutils import Matrix
    from addon.blender import compat
    bones = [("mixamorig:" + n, ("mixamorig:" + p) if p else None, h, t, r, c) for n, p, h, t, r, c in humanoid_bones()]
    ob = edit_armature(bpy, "Armature", bones)
    animate_randomly(bpy, ob, np.random.default_rng(0), frames=FRAMES, scale_sigma=0.0, action_name="Walk",
                     modes={pb.name: "QUATERNION" for pb in ob.pose.bones})
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end, scene.render.fps = 1, 30, 30
    fix = Matrix.Rotation(-math.pi / 2, 4, "X") @ Matrix.Scale(100.0, 4)
    ob.data.transform(fix)
    ob.matrix_world = ob.matrix_world @ fix.inverted()
    for fc in compat.channels_for(ob, ob.animation_data.action).fcurves:
        if fc.data_path.endswith(".location"):     # bone-axis locations: 100x the units, as the bones
            for kp in fc.keyframe_points:
                kp.co[1] *= 100.0
            fc.update()
    bpy.context.view_layer.update()
    return ob


def world_heads(bpy, ob, frames):
    """{bone name: (F, 3) world head positions} as Blender plays ``frames``."""
    pose = np.array(ob.matrix_world) @ blender_pose_matrices(bpy, ob, frames)
    return {b.name: pose[:, j, :3, 3] for j, b in enumerate(ob.pose.bones)}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The character's world motion, and the .fbx and .glb files Blender's exporters write of it.

    With the bpy 4.2 module the glTF exporter leaves the process to crash when Python exits
    (a Blender bug: the run segfaults after its last test), so there the files are written by
    a child process; its files are then checked like any other (every test imports them).
    """
    import bpy
    folder = tmp_path_factory.mktemp("exported")
    if bpy.app.version < (4, 3, 0) and not bpy.app.binary_path:
        return _export_in_a_child(folder)
    return export_files(bpy, folder)


def export_files(bpy, folder):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ob = mixamo_like(bpy)
    want = world_heads(bpy, ob, FRAMES)
    bpy.ops.object.select_all(action="DESELECT")
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob
    fbx, glb = folder / "walk.fbx", folder / "walk.glb"
    bpy.ops.export_scene.fbx(filepath=str(fbx), use_selection=True, object_types={"ARMATURE"},
                             add_leaf_bones=False, bake_anim=True, bake_anim_use_all_actions=False,
                             bake_anim_use_nla_strips=False)
    bpy.ops.export_scene.gltf(filepath=str(glb), export_format="GLB", use_selection=True, export_animations=True)
    return {"want": want, "fbx": fbx, "glb": glb}


def _export_in_a_child(folder):
    import os
    import subprocess
    import sys
    from tests.conftest import REPO
    script = ("import sys, numpy as np, bpy; from pathlib import Path; "
              "from tests.blender.test_importers import export_files; "
              "out = export_files(bpy, Path(sys.argv[1])); "
              "np.savez(Path(sys.argv[1]) / 'want.npz', **out['want']); print('exported', flush=True)")
    proc = subprocess.run([sys.executable, "-c", script, str(folder)], capture_output=True, text=True,
                          cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), timeout=300)
    assert "exported" in proc.stdout, proc.stderr[-2000:]     # written whole before the exit crash
    want = dict(np.load(folder / "want.npz"))
    return {"want": want, "fbx": folder / "walk.fbx", "glb": folder / "walk.glb"}


def imported(bpy, path):
    from addon.blender.importers import import_motion
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = 30        # glTF keys are seconds: they land on this rate's frames
    (ob,) = import_motion(path)
    return ob


@pytest.mark.parametrize("kind", ["fbx", "glb"])
def test_import_keeps_the_rig_as_the_file_has_it(bpy, exported, kind):
    ob = imported(bpy, exported[kind])
    assert ob.name == "Armature" and ob.data.bones[0].name == "mixamorig:Hips" and len(ob.data.bones) == 17
    np.testing.assert_allclose(np.array(ob.matrix_world.to_euler()), [math.pi / 2, 0, 0], atol=1e-6)
    np.testing.assert_allclose(np.array(ob.matrix_world.to_scale()), [0.01] * 3, rtol=1e-6)
    assert bpy.context.scene.render.fps == 30
    # Blender's FBX round trip puts frame 1 on frame 2; glTF keeps the frames at the same rate.
    shift = ob.animation_data.action.frame_range[0] - 1
    assert shift == (1.0 if kind == "fbx" else 0.0)
    got = world_heads(bpy, ob, FRAMES + shift)
    for name, heads in exported["want"].items():
        np.testing.assert_allclose(got[name], heads, atol=1e-5, err_msg=name)


@pytest.mark.parametrize("kind", ["fbx", "glb"])
def test_resample_of_an_imported_character_plays_its_timing(bpy, exported, kind):
    ob = imported(bpy, exported[kind])
    first, last = (float(f) for f in ob.animation_data.action.frame_range)
    n_out = round((last - first) / 30 * 24) + 1
    times = np.arange(n_out) * 30 / 24
    times[-1] = last - first
    want = world_heads(bpy, ob, first + times)
    run_edit("resample", ob, fps=24.0)
    got = world_heads(bpy, ob, first + np.arange(n_out))
    for name in want:
        np.testing.assert_allclose(got[name], want[name], atol=1e-5, err_msg=name)


@pytest.mark.parametrize("kind", ["fbx", "glb"])
def test_transition_of_an_imported_character_aligns_on_the_world_ground(bpy, exported, kind):
    """A clip into a later part of itself: at the cut the hips stand where they were, on the world's
    ground plane (the armature's own Z is the world's -Y here), with the same world heading."""
    ob = imported(bpy, exported[kind])
    first = ob.animation_data.action.frame_range[0]
    hips = "mixamorig:Hips"
    at_cut = world_heads(bpy, ob, [first + 14])[hips][0]
    result = run_edit("transition", ob, to_action=ob.animation_data.action.name, cut=(first + 14, first + 4),
                      blend=4.0)
    out = world_heads(bpy, ob, [first + 14])[hips][0]
    np.testing.assert_allclose(out[:2], at_cut[:2], atol=1e-5)
    assert result.quality["feet"], result.quality


@pytest.mark.parametrize("name, data, message", [
    ("garbage.fbx", b"not an fbx file at all", "cannot import garbage.fbx"),
    ("garbage.glb", b"glTF\x02\x00\x00\x00garbage", "cannot import garbage.glb"),
    ("take.obj", b"v 0 0 0", "expected a .bvh, .fbx, .glb or .gltf file"),
])
def test_bad_files_are_one_line_errors(bpy, tmp_path, name, data, message):
    from addon.blender.importers import import_motion
    from addon.core.errors import InputError
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(InputError, match=message) as info:
        import_motion(path)
    assert "\n" not in str(info.value) and not bpy.data.objects


@pytest.mark.parametrize("kwargs, message", [
    ({"scale": 0.0}, "import scale must be between"),
    ({"scale": float("nan")}, "import scale must be between"),
    ({"primary_bone_axis": "W"}, "bone axes must be one of"),
    ({"primary_bone_axis": "X", "secondary_bone_axis": "-X"}, "must differ"),
])
def test_import_options_are_checked(kwargs, message):
    from addon.blender.importers import ImportOptions
    from addon.core.errors import InputError
    with pytest.raises(InputError, match=message):
        ImportOptions(**kwargs).check()


def test_the_command_line_takes_fbx_and_gltf_like_bvh(bpy, exported, tmp_path, capfd):
    """IN an .fbx, --to a .glb, in one process (addon.cli.main): the result keeps the file's transform."""
    import json
    from addon.cli import main
    out = tmp_path / "walk_then_walk.blend"
    capfd.readouterr()
    assert main(["transition", str(exported["fbx"]), "--to", str(exported["glb"]), "--cut", "20:10",
                 "-o", str(out), "--json"]) == 0
    data = json.loads(capfd.readouterr().out.strip().splitlines()[-1])
    # The glTF importer names the action after the animation, and 4.2 also after the armature it makes.
    assert data["armature"] == "Armature" and data["to_action"].startswith("Walk") and data["cut_a"] == 20.0
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capfd.readouterr().out.strip().splitlines()[-1])
    assert info["armatures"][0]["action"] == data["action"] and len(info["armatures"]) == 1
    assert main(["resample", str(exported["fbx"]), "--fps", "24", "--fbx-bone-axes", "Q,X",
                 "-o", str(tmp_path / "r.blend")]) == 2
    assert "error: bone axes must be one of" in capfd.readouterr().err
    assert not (tmp_path / "r.blend").exists()


def test_an_fbx_with_a_light_imports(bpy, tmp_path):
    """Blender's FBX importer sets light.cycles.cast_shadow, which Cycles' settings do not have; 5.0
    raises there, so without compat.fbx_importer_lights every FBX holding a light fails. The light comes in, the rig with its
    motion, and nothing of the workaround stays behind."""
    from addon.blender import compat
    from addon.blender.importers import import_motion
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ob = mixamo_like(bpy)
    want = world_heads(bpy, ob, FRAMES)
    light = bpy.data.objects.new("Key", bpy.data.lights.new("Key", "SUN"))
    bpy.context.scene.collection.objects.link(light)
    path = tmp_path / "walk_and_light.fbx"
    bpy.ops.export_scene.fbx(filepath=str(path), object_types={"ARMATURE", "LIGHT"}, add_leaf_bones=False,
                             bake_anim=True, bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = 30
    settings = compat._cycles_light_settings()
    had_cast_shadow = settings is not None and "cast_shadow" in settings.bl_rna.properties
    (rig,) = import_motion(path)
    (lamp,) = bpy.data.lights
    assert lamp.type == "SUN" and bpy.data.objects["Key"].data == lamp
    shift = rig.animation_data.action.frame_range[0] - 1       # the FBX round trip starts on frame 2
    got = world_heads(bpy, rig, FRAMES + shift)
    for name, heads in want.items():
        np.testing.assert_allclose(got[name], heads, atol=1e-5, err_msg=name)
    assert compat._cycles_light_settings() is None or \
        ("cast_shadow" in compat._cycles_light_settings().bl_rna.properties) == had_cast_shadow
    assert had_cast_shadow or "cast_shadow" not in lamp.cycles.keys()


@pytest.mark.parametrize("kind", ["glb", "fbx"])
def test_an_action_is_found_by_the_name_the_file_has(bpy, exported, kind):
    """The open file already has the character (an object 'Armature', an action of the file's name, such as
    'Walk' or 'Armature|Scene'): the importer names the new ones 'Walk.001' or 'Armature.001|Scene'. The
    name the file has (what ``info`` prints) still finds it; an unknown name is a one-line error listing
    the file's names (it was a ReferenceError: the list was made after the actions were removed)."""
    import re
    from addon.blender.files import load_action_file
    from addon.core.errors import InputError
    imported(bpy, exported[kind])
    (name,) = [a.name for a in bpy.data.actions]          # as the file has it: imported into an empty file
    action, owner, _fps, temporary = load_action_file(exported[kind], name, 1.0)
    assert action.name != name and owner in temporary and owner.animation_data.action == action
    with pytest.raises(InputError, match=rf"{exported[kind].name} has no action named 'Nope' "
                                         rf"\(it has {re.escape(name)}\)$"):
        load_action_file(exported[kind], "Nope", 1.0)
