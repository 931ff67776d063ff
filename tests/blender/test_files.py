"""addon.blender.files: opening inputs, picking armatures, saving safely, actions from other files.

Checked against Blender itself: files are opened again after saving, scripts are
proven live before checking they are not run, BVH rates are those Blender's importer
sets, and brought-in actions play on their armatures.
"""
import os

import pytest

from tests.builders import edit_armature, humanoid_bones, key_curve

BONES = humanoid_bones()[:3]  # Hips > Spine > Spine1

# Two joints, three frames at 25 fps (Frame Time 0.04). Chest sits 5 units above the root.
SMALL_BVH = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 5 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.04
0 0 0 0 0 0 0 0 0
1 2 3 0 0 0 0 0 0
2 4 6 0 90 0 0 0 0
"""


def _files():
    from addon.blender import files
    return files


def _input_error():
    from addon.core.errors import InputError
    return InputError


def _one_line(exc_info):
    text = str(exc_info.value)
    assert text and "\n" not in text and "Traceback" not in text, text
    return text


def _write_bvh(path, text=SMALL_BVH, newline="\n"):
    path.write_bytes(text.replace("\n", newline).encode("ascii"))
    return path


def _fps(bpy):
    render = bpy.context.scene.render
    return render.fps / render.fps_base


def _listing(folder):
    return sorted(os.listdir(folder))


def _rig(bpy, name):
    return edit_armature(bpy, name, BONES)


def _hips_x(bpy, ob, frame):
    bpy.context.scene.frame_set(frame)
    return ob.pose.bones["Hips"].location[0]


def _make_source_blend(bpy, path, second_animated=False):
    """src.blend: armature Src playing "Walk" (Hips x 0 -> 2 over frames 1..11), a spare action
    "Other" (Hips y 0 -> 4, fake user), scene "SrcScene" at 30 fps."""
    from addon.blender import compat
    bpy.ops.wm.read_factory_settings(use_empty=True)
    src = _rig(bpy, "Src")
    hips_loc = src.pose.bones["Hips"].path_from_id("location")
    other, bag = compat.new_action_for(src, "Other")
    key_curve(bpy, bag, src, hips_loc, 1, "Hips", [1, 11], [0.0, 4.0])
    other.use_fake_user = True
    walk, bag = compat.new_action_for(src, "Walk")
    key_curve(bpy, bag, src, hips_loc, 0, "Hips", [1, 11], [0.0, 2.0])
    if second_animated:
        src2 = _rig(bpy, "Src2")
        _, bag2 = compat.new_action_for(src2, "Run")
        key_curve(bpy, bag2, src2, hips_loc, 2, "Hips", [1, 2], [0.0, 1.0])
    bpy.context.scene.render.fps = 30
    bpy.context.scene.name = "SrcScene"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return path


def _target_scene(bpy):
    """The open file: armature Tgt with its own action called "Walk" (Hips x = 9)."""
    from addon.blender import compat
    tgt = _rig(bpy, "Tgt")
    local, bag = compat.new_action_for(tgt, "Walk")
    key_curve(bpy, bag, tgt, tgt.pose.bones["Hips"].path_from_id("location"), 0, "Hips", [1, 2], [9.0, 9.0])
    return tgt, local


def _curve_keys(action):
    from addon.blender import compat
    return {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points]
            for fc in compat.all_fcurves(action)}


# ---------------------------------------------------------------------------------------------
# open_input


def test_open_input_blend_does_not_run_registered_scripts(bpy, tmp_path):
    files = _files()
    marker = tmp_path / "script-ran.txt"
    text = bpy.data.texts.new("trap.py")
    text.write("import bpy\n"
               "bpy.app.driver_namespace['motion_toolkit_trap'] = True\n"
               f"open({str(marker)!r}, 'w').write('ran')\n")
    text.use_module = True  # "Register": runs on load when scripts are allowed
    _rig(bpy, "Rig")
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Empty", None))  # not an armature
    path = tmp_path / "trap.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        arms = files.open_input(path)
        assert [o.name for o in arms] == ["Rig"] and "Empty" in bpy.data.objects
        assert bpy.data.filepath == str(path) and "trap.py" in bpy.data.texts  # really loaded
        assert not marker.exists()
        assert "motion_toolkit_trap" not in bpy.app.driver_namespace
        # The trap is live: the same file with scripts allowed runs it.
        bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=True)
        assert marker.exists() and bpy.app.driver_namespace.get("motion_toolkit_trap") is True
    finally:
        bpy.app.driver_namespace.pop("motion_toolkit_trap", None)


def test_open_input_bvh_sets_the_scene_fps_from_the_frame_time(bpy, mocap_dir):
    files = _files()
    _rig(bpy, "Stray")  # the BVH goes into an empty scene
    arms = files.open_input(mocap_dir / "cmu_12_01_walk.bvh")
    assert len(arms) == 1 and arms[0].type == "ARMATURE"
    assert set(bpy.data.objects) == set(arms)
    assert _fps(bpy) == pytest.approx(120.00048, abs=1e-3)  # Frame Time: .0083333
    from addon.blender import compat
    curves = compat.channels_for(arms[0], arms[0].animation_data.action).fcurves
    assert {len(fc.keyframe_points) for fc in curves} == {524}  # Frames: 524


def test_open_input_bvh_scale(bpy, tmp_path):
    files = _files()
    path = _write_bvh(tmp_path / "small.bvh")
    heights = []
    for scale in (1.0, 2.0):
        (ob,) = files.open_input(path, bvh_scale=scale)
        heights.append(ob.data.bones["Chest"].head_local.z)  # BVH Y up is Blender's Z
    assert heights == pytest.approx([5.0, 10.0])
    assert _fps(bpy) == pytest.approx(25.0)


@pytest.mark.parametrize("name, content, words", [
    ("missing.blend", None, "not found"),
    ("missing.bvh", None, "not found"),
    ("notes.txt", b"hello", "expected a .blend, .bvh, .fbx, .glb or .gltf"),
    ("noext", b"hello", "expected a .blend, .bvh, .fbx, .glb or .gltf"),
    ("garbage.blend", b"this is not a blend file at all" * 10, "cannot open"),
    ("garbage.bvh", b"HIERARCHY\nROOT\n{ nonsense", "cannot import"),
])
def test_open_input_errors_are_one_line(bpy, tmp_path, name, content, words):
    files = _files()
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(_input_error()) as info:
        files.open_input(path)
    text = _one_line(info)
    assert words in text and name in text


def test_open_input_blend_from_a_newer_format(bpy, tmp_path):
    """A 5.0-format header: 4.2 names the reason, 5.0 fails to read the broken body. Both one line."""
    files = _files()
    path = tmp_path / "future.blend"
    path.write_bytes(b"BLENDER17-01v0500" + b"\0" * 64)
    with pytest.raises(_input_error()) as info:
        files.open_input(path)
    text = _one_line(info)
    assert "future.blend" in text
    if bpy.app.version < (4, 5, 0):
        assert "5.0" in text


# ---------------------------------------------------------------------------------------------
# pick_armature


def test_pick_armature_counts(bpy):
    files = _files()
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Thing", None))
    with pytest.raises(_input_error()) as info:
        files.pick_armature()
    assert "no armature" in _one_line(info)
    a = _rig(bpy, "Alpha")
    assert files.pick_armature() == a
    b = _rig(bpy, "Beta")
    with pytest.raises(_input_error()) as info:
        files.pick_armature()
    text = _one_line(info)
    assert "2 armatures" in text and "Alpha" in text and "Beta" in text
    assert files.pick_armature("Beta") == b and files.pick_armature("Alpha") == a


def test_pick_armature_by_name_errors(bpy):
    files = _files()
    _rig(bpy, "Alpha")
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Thing", None))
    with pytest.raises(_input_error()) as info:
        files.pick_armature("Nope")
    assert "Nope" in _one_line(info)
    with pytest.raises(_input_error()) as info:
        files.pick_armature("Thing")
    text = _one_line(info)
    assert "Thing" in text and "not an armature" in text and "empty" in text


# ---------------------------------------------------------------------------------------------
# save_atomically


def test_save_atomically_writes_a_file_that_opens(bpy, tmp_path):
    files = _files()
    _rig(bpy, "Saved")
    out = tmp_path / "out.blend"
    files.save_atomically(out)
    assert _listing(tmp_path) == ["out.blend"]
    assert bpy.data.filepath == ""  # a copy: the open file keeps its (lack of a) name
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    assert "Saved" in bpy.data.objects and bpy.data.objects["Saved"].type == "ARMATURE"


def test_save_atomically_replaces_an_existing_output(bpy, tmp_path):
    files = _files()
    out = tmp_path / "out.blend"
    _rig(bpy, "First")
    files.save_atomically(out)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    _rig(bpy, "Second")
    files.save_atomically(str(out))  # a str works as well as a Path
    assert _listing(tmp_path) == ["out.blend"]  # no temporary file, no out.blend1 backup
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    assert sorted(o.name for o in bpy.data.objects) == ["Second"]


def test_save_atomically_in_place(bpy, tmp_path):
    files = _files()
    path = tmp_path / "work.blend"
    _rig(bpy, "Before")
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    files.open_input(path)
    bpy.data.objects["Before"].name = "After"
    files.save_atomically(path)
    assert _listing(tmp_path) == ["work.blend"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    files.open_input(path)
    assert [o.name for o in bpy.data.objects] == ["After"]


class _FailingWm:
    """bpy.ops.wm whose save_as_mainfile writes part of the file, then fails like an operator."""

    def __init__(self, real):
        self._real = real
        self.calls = []

    def save_as_mainfile(self, **kwargs):
        self.calls.append(kwargs)
        with open(kwargs["filepath"], "wb") as fh:
            fh.write(b"BLENDER-v402 half a file")
        raise RuntimeError("Error: Cannot open file for writing: disk full\n")

    def __getattr__(self, name):
        return getattr(self._real, name)


def test_save_atomically_failure_keeps_the_existing_output(bpy, tmp_path, monkeypatch):
    files = _files()
    out = tmp_path / "out.blend"
    _rig(bpy, "Old")
    files.save_atomically(out)
    before = out.read_bytes()
    _rig(bpy, "New")
    failing = _FailingWm(bpy.ops.wm)
    # bpy.ops makes its submodules on access: put a fake in the module's dict (removed on undo).
    monkeypatch.setitem(vars(bpy.ops), "wm", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        files.save_atomically(out)
    monkeypatch.undo()
    assert len(failing.calls) == 1 and failing.calls[0]["filepath"] != str(out)
    assert out.read_bytes() == before
    assert _listing(tmp_path) == ["out.blend"]


def test_save_atomically_failed_rename_leaves_no_temporary_files(bpy, tmp_path):
    files = _files()
    (tmp_path / "out.blend").mkdir()  # the rename onto it fails (IsADirectoryError)
    with pytest.raises(OSError):
        files.save_atomically(tmp_path / "out.blend")
    assert _listing(tmp_path) == ["out.blend"]


# ---------------------------------------------------------------------------------------------
# check_output


def test_check_output_accepts_a_new_blend(tmp_path):
    files = _files()
    assert files.check_output(tmp_path / "out.blend", [tmp_path / "in.blend"]) == tmp_path / "out.blend"
    assert files.check_output(str(tmp_path / "OUT.BLEND"), []) == tmp_path / "OUT.BLEND"


def test_check_output_messages(tmp_path):
    files = _files()
    InputError = _input_error()
    src = tmp_path / "in.blend"
    src.write_bytes(b"x")
    with pytest.raises(InputError) as info:
        files.check_output(tmp_path / "out.txt", [src])
    assert ".blend" in _one_line(info) and "out.txt" in str(info.value)
    with pytest.raises(InputError) as info:
        files.check_output(tmp_path / "nowhere" / "out.blend", [src])
    text = _one_line(info)
    assert "folder does not exist" in text and "nowhere" in text
    same = tmp_path / "sub" / ".." / "in.blend"  # the input, spelt differently
    (tmp_path / "sub").mkdir()
    with pytest.raises(InputError) as info:
        files.check_output(same, [src])
    assert "--in-place" in _one_line(info)
    assert files.check_output(same, [src], in_place=True) == same
    # Other inputs do not count: only an output equal to one of them is refused.
    assert files.check_output(tmp_path / "other.blend", [src, tmp_path / "x.bvh"]) == tmp_path / "other.blend"


# ---------------------------------------------------------------------------------------------
# bvh_fps


@pytest.mark.parametrize("newline, frame_time", [
    ("\n", "Frame Time: 0.04"),
    ("\r\n", "Frame Time: 0.04"),
    ("\r\n", "  FRAME TIME:\t0.040000"),
], ids=["lf", "crlf", "crlf-indented-upper-tab"])
def test_bvh_fps_matches_blenders_importer(bpy, tmp_path, newline, frame_time):
    files = _files()
    path = _write_bvh(tmp_path / "small.bvh", SMALL_BVH.replace("Frame Time: 0.04", frame_time), newline)
    assert (b"\r\n" in path.read_bytes()) == (newline == "\r\n")
    assert files.bvh_fps(path) == pytest.approx(25.0)
    files.open_input(path)  # the importer reads the same file and sets the scene's rate
    assert _fps(bpy) == pytest.approx(25.0, rel=1e-6)


def test_bvh_fps_on_real_mocap(mocap_dir):
    assert _files().bvh_fps(mocap_dir / "cmu_12_01_walk.bvh") == pytest.approx(120.00048, abs=1e-4)


@pytest.mark.parametrize("frame_time_line", [None, "Frame Time: 0", "Frame Time: -0.04"])
def test_bvh_fps_without_a_valid_frame_time(tmp_path, frame_time_line):
    files = _files()
    lines = [ln for ln in SMALL_BVH.splitlines() if not ln.startswith("Frame Time:")]
    if frame_time_line:
        lines.insert(lines.index("Frames: 3") + 1, frame_time_line)
    path = tmp_path / "untimed.bvh"
    path.write_text("\r\n".join(lines) + "\r\n")
    with pytest.raises(_input_error()) as info:
        files.bvh_fps(path)
    text = _one_line(info)
    assert "untimed.bvh" in text and "Frame Time" in text


def test_bvh_fps_non_numeric_frame_time_is_an_input_error(tmp_path):
    path = tmp_path / "bad.bvh"
    path.write_text(SMALL_BVH.replace("Frame Time: 0.04", "Frame Time: fast"))
    with pytest.raises(_input_error()):
        _files().bvh_fps(path)


# ---------------------------------------------------------------------------------------------
# load_action_file / remove_temporary


def test_load_action_file_bvh(bpy, tmp_path):
    files = _files()
    path = _write_bvh(tmp_path / "upper.bvh")
    tgt, local = _target_scene(bpy)
    scene = bpy.context.scene
    before = (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end)
    action, arm, fps, temporary = files.load_action_file(path, "Upper", 1.0)
    assert action.name == "Upper" and fps == pytest.approx(25.0)
    assert arm.type == "ARMATURE" and arm.animation_data.action == action and arm.name in scene.objects
    assert temporary == [arm]
    assert tuple(action.frame_range) == pytest.approx((1.0, 3.0))  # one key per BVH frame
    # The open file's scene keeps its rate and range.
    assert (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end) == before
    assert tgt.animation_data.action == local

    arm_name, data_name = arm.name, arm.data.name
    files.remove_temporary(temporary, keep=[action])
    assert arm_name not in bpy.data.objects and data_name not in bpy.data.armatures
    assert [o.name for o in bpy.data.objects] == ["Tgt"]
    assert "Upper" in bpy.data.actions and bpy.data.actions["Upper"].use_fake_user
    # The fake user keeps it in a saved file.
    saved = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    bpy.ops.wm.open_mainfile(filepath=str(saved), load_ui=False)
    assert "Upper" in bpy.data.actions and "upper" not in bpy.data.objects


def test_load_action_file_bvh_keeps_the_importers_name_without_one(bpy, tmp_path):
    files = _files()
    path = _write_bvh(tmp_path / "upper.bvh")
    names_before = set(bpy.data.actions.keys())
    action, arm, fps, temporary = files.load_action_file(path, None, 1.0)
    assert action.name not in names_before and action == arm.animation_data.action
    files.remove_temporary(temporary, keep=[action])
    assert action.use_fake_user and not bpy.data.objects


def test_load_action_file_bvh_error_leaves_no_armature(bpy, tmp_path):
    files = _files()
    path = tmp_path / "untimed.bvh"
    path.write_text(SMALL_BVH.replace("Frame Time: 0.04", "Frame Time: 0"))
    _target_scene(bpy)
    with pytest.raises(_input_error()):
        files.load_action_file(path, "Upper", 1.0)
    assert [o.name for o in bpy.data.objects] == ["Tgt"]


def test_load_action_file_blend_named_action(bpy, tmp_path):
    files = _files()
    src = _make_source_blend(bpy, tmp_path / "src.blend")
    tgt, local = _target_scene(bpy)
    local_keys = _curve_keys(local)
    scenes_before = set(bpy.data.scenes.keys())
    action, owner, fps, temporary = files.load_action_file(src, "Walk", 1.0)
    # The file's copy, not the open file's action of the same name.
    assert action != local and action.name.startswith("Walk") and _curve_keys(local) == local_keys
    assert list(_curve_keys(action)) == [('pose.bones["Hips"].location', 0)]
    assert owner.name == "Src" and owner.type == "ARMATURE" and owner.name in bpy.context.scene.objects
    assert fps == pytest.approx(30.0)
    assert owner in temporary and any(isinstance(t, bpy.types.Scene) for t in temporary)
    assert owner.animation_data.action == action
    assert _hips_x(bpy, owner, 6) == pytest.approx(1.0)  # Blender plays it on its armature
    assert _hips_x(bpy, tgt, 6) == pytest.approx(9.0)    # and the open file's armature is untouched

    files.remove_temporary(temporary, keep=[action])
    assert [o.name for o in bpy.data.objects] == ["Tgt"]
    assert set(bpy.data.scenes.keys()) == scenes_before
    assert action.use_fake_user and action.name in bpy.data.actions
    assert tgt.animation_data.action == local


def test_load_action_file_blend_unassigned_action(bpy, tmp_path):
    """An action no object plays: its armature is the file's armature."""
    files = _files()
    src = _make_source_blend(bpy, tmp_path / "src.blend")
    _target_scene(bpy)
    action, owner, fps, temporary = files.load_action_file(src, "Other", 1.0)
    assert action.name == "Other" and owner.name == "Src" and fps == pytest.approx(30.0)
    assert _curve_keys(action) == {('pose.bones["Hips"].location', 1): [(1.0, 0.0), (11.0, 4.0)]}
    files.remove_temporary(temporary, keep=[action])
    assert "Other" in bpy.data.actions


def test_load_action_file_keeps_an_unassigned_named_action_when_saved(bpy, tmp_path):
    files = _files()
    src = _make_source_blend(bpy, tmp_path / "src.blend")
    _target_scene(bpy)
    before = set(bpy.data.actions)
    action, owner, fps, temporary = files.load_action_file(src, "Other", 1.0)
    appended_with_it = set(bpy.data.actions) - before - {action}
    assert appended_with_it                # the temporary armature's own action came along ...
    files.remove_temporary(temporary, keep=[action])
    assert set(bpy.data.actions) == before | {action}      # ... and goes with it
    saved = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    bpy.ops.wm.open_mainfile(filepath=str(saved), load_ui=False)
    assert "Other" in bpy.data.actions


def test_load_action_file_owner_when_the_open_file_has_an_object_of_that_name(bpy, tmp_path):
    """Both files have an armature "Src" (as two files both have "Armature"): the appended copy is renamed,
    and an unassigned action's armature must still be the file's, not the open file's."""
    files = _files()
    src = _make_source_blend(bpy, tmp_path / "src.blend")
    mine = edit_armature(bpy, "Src", [("Root", None, (0, 0, 0), (0, 0, 1), 0, False)])
    action, owner, fps, temporary = files.load_action_file(src, "Other", 1.0)
    assert owner != mine and owner in temporary
    assert [b.name for b in owner.data.bones] == [b[0] for b in BONES]
    files.remove_temporary(temporary, keep=[action])
    assert [o.name for o in bpy.data.objects] == ["Src"]


def test_load_action_file_blend_without_a_name_takes_the_animated_armature(bpy, tmp_path):
    files = _files()
    src = _make_source_blend(bpy, tmp_path / "src.blend")
    _target_scene(bpy)
    action, owner, fps, temporary = files.load_action_file(src, None, 1.0)
    assert owner.name == "Src" and owner.animation_data.action == action
    assert list(_curve_keys(action)) == [('pose.bones["Hips"].location', 0)]  # Walk's curve
    files.remove_temporary(temporary, keep=[action])


def test_load_action_file_blend_errors(bpy, tmp_path):
    files = _files()
    InputError = _input_error()
    src = _make_source_blend(bpy, tmp_path / "src.blend")
    two = _make_source_blend(bpy, tmp_path / "two.blend", second_animated=True)
    _target_scene(bpy)
    state = lambda: (sorted(bpy.data.objects.keys()), sorted(bpy.data.scenes.keys()),  # noqa: E731
                     sorted(bpy.data.armatures.keys()))
    before = state()
    with pytest.raises(InputError) as info:
        files.load_action_file(src, "Nope", 1.0)
    text = _one_line(info)
    assert "Nope" in text and "src.blend" in text
    assert state() == before  # nothing brought in
    with pytest.raises(InputError) as info:
        files.load_action_file(tmp_path / "absent.blend", "Walk", 1.0)
    assert "not found" in _one_line(info) and "absent.blend" in str(info.value)
    with pytest.raises(InputError) as info:
        files.load_action_file(two, None, 1.0)  # two animated armatures: which action?
    assert "two.blend:ACTION" in _one_line(info)
    assert state()[:2] == before[:2]  # the temporary objects and scene were removed


def test_load_action_file_from_the_open_file(bpy, tmp_path):
    files = _files()
    _, local = _target_scene(bpy)
    path = tmp_path / "work.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    local = bpy.data.actions["Walk"]
    assert files.load_action_file(path, "Walk", 1.0) == (local, None, None, [])
    # Without a name: the action of the file's only animated armature, as for any other file.
    assert files.load_action_file(path, None, 1.0) == (local, None, None, [])
    # With two animated armatures it cannot tell: name it.
    other = _rig(bpy, "Other")
    other.animation_data_create().action = local
    with pytest.raises(_input_error()) as info:
        files.load_action_file(path, None, 1.0)
    assert "work.blend:ACTION" in _one_line(info)


# ---------------------------------------------------------------------------------------------
# FileActions


def test_file_actions_resolves_names_and_files(bpy, tmp_path):
    files = _files()
    src = _make_source_blend(bpy, tmp_path / "src.blend")
    bvh = _write_bvh(tmp_path / "upper.bvh")
    tgt, local = _target_scene(bpy)
    with files.FileActions(bvh_scale=2.0) as resolve:
        ref = resolve("Walk")
        assert (ref.action, ref.owner, ref.fps) == (local, None, None)
        from_bvh = resolve(str(bvh))
        assert from_bvh.owner.type == "ARMATURE" and from_bvh.owner.animation_data.action == from_bvh.action
        assert from_bvh.fps == pytest.approx(25.0)
        assert from_bvh.owner.data.bones["Chest"].head_local.z == pytest.approx(10.0)  # bvh_scale used
        from_blend = resolve(f"{src}:Other")
        assert from_blend.action.name == "Other" and from_blend.owner.name == "Src"
        assert from_blend.fps == pytest.approx(30.0)
        with pytest.raises(_input_error()) as info:
            resolve("Nope")
        assert "Nope" in _one_line(info)
        assert len(bpy.data.objects) == 3
        bvh_action = from_bvh.action
    # Closed: the temporary armatures and scene are gone, the actions stay.
    assert [o.name for o in bpy.data.objects] == ["Tgt"] and len(bpy.data.scenes) == 1
    assert bvh_action.use_fake_user and bvh_action.name in bpy.data.actions
    assert tgt.animation_data.action == local


def test_file_actions_closes_on_error(bpy, tmp_path):
    files = _files()
    bvh = _write_bvh(tmp_path / "upper.bvh")
    _target_scene(bpy)
    with pytest.raises(RuntimeError, match="edit failed"):
        with files.FileActions() as resolve:
            resolve(f"{bvh}:Upper")
            assert len(bpy.data.objects) == 2
            raise RuntimeError("edit failed")
    assert [o.name for o in bpy.data.objects] == ["Tgt"]
    assert bpy.data.actions["Upper"].use_fake_user


def test_a_bvh_rate_blender_cannot_play_is_refused_before_importing(bpy, tmp_path):
    """A frame time of 1e-300 s (1e300 fps) crashed Blender's importer: refused, nothing imported."""
    files = _files()
    path = _write_bvh(tmp_path / "tiny.bvh", SMALL_BVH.replace("Frame Time: 0.04", "Frame Time: 1e-300"))
    objects = set(bpy.data.objects)
    with pytest.raises(_input_error()) as exc:
        files.load_action_file(path, None, 1.0)
    assert "the frame time 1e-300 s is 1e+300 frames per second, more than 32767" in _one_line(exc)
    assert set(bpy.data.objects) == objects
