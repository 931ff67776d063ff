"""Linked (library) armatures and actions, library overrides, and NLA (issue 9, items 3 and 8).

What sticks was decided by saving and reloading (``scene.frame_set`` + ``pose_bone.matrix``):

* an armature linked from a library is refused: a new action assigned to it lives in memory only,
  the saved file keeps the link and plays the library's action again (at the edit's scene rate);
* a library override (editable, or a system override made by a hierarchy override) is edited like
  a local armature: its ``animation_data.action`` (and 4.4+ slot) assignment is saved as an override
  property, and the reloaded file plays the result;
* a local armature playing a linked action is edited (the result is a new local action);
* NLA tweak mode is refused (``animation_data.action`` is the strip's and read-only), and an armature
  whose motion is only in NLA strips gets a message naming the strips' actions;
* nothing changes when an edit is refused: no new action, the scene's rate and range as they were.

Every edit runs here through the CLI (``python -m addon.cli``, a subprocess) and through its operator
(``bpy.ops.motion.*``), and the result is saved and reloaded.
"""
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from tests.builders import animate_randomly, edit_armature, humanoid_bones
from tests.conftest import REPO, _bpy

FRAMES = (1, 4, 8, 12, 15)      # frames compared (the resampled result has 15)

# (edit, CLI arguments, operator, operator properties), the same edit either way.
EDITS = [
    ("resample", ["--fps", "12"], "resample", {"fps": 12.0}),
    ("freeze", ["--bones", "LeftArm", "--rest"], "freeze_joints", {"bones": "LeftArm", "value": "rest"}),
    ("splice", ["--upper", "Wave"], "splice_upper_body", {"upper_action": "Wave"}),
    ("transition", ["--to", "Wave", "--cut", "10:5", "--blend", "4"], "transition",
     {"to_action": "Wave", "use_cut": True, "cut_a": 10, "cut_b": 5, "use_blend": True, "blend": 4.0}),
]


# ------------------------------------------------------------------------------------------- files

def make_library(bpy, folder):
    """lib.blend: armature 'Hero' (in collection 'HeroRig') playing 'Walk' (frames 1..29 at 24 fps, so that
    12 fps keeps every other frame)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ob = edit_armature(bpy, "Hero", humanoid_bones())
    modes = {pb.name: "QUATERNION" for pb in ob.pose.bones}
    animate_randomly(bpy, ob, np.random.default_rng(1), frames=np.arange(1, 30), scale_sigma=0.0,
                     action_name="Walk", with_location=False, modes=modes)
    col = bpy.data.collections.new("HeroRig")
    bpy.context.scene.collection.children.link(col)
    col.objects.link(ob)
    bpy.context.scene.collection.objects.unlink(ob)
    path = folder / "lib.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def _local_wave(bpy, ob):
    """A local 'Wave' action for ``ob``'s bones (fake user), for splice and transition."""
    tmp = edit_armature(bpy, "WaveRig", humanoid_bones())
    wave = animate_randomly(bpy, tmp, np.random.default_rng(2), frames=np.arange(1, 21), scale_sigma=0.0,
                            action_name="Wave", with_location=False,
                            modes={pb.name: "QUATERNION" for pb in tmp.pose.bones})
    if hasattr(wave, "slots"):
        wave.slots[0].name_display = ob.name      # a slot named after the armature (OBHero)
    wave.use_fake_user = True
    bpy.data.objects.remove(tmp)
    return wave


def _link(bpy, lib, **what):
    with bpy.data.libraries.load(str(lib), link=True) as (_src, dst):
        for key, names in what.items():
            setattr(dst, key, names)
    return dst


def make_shot(bpy, folder, lib, kind):
    """A shot file using the library's rig: kind 'linked' (the object linked into the scene), 'override'
    (an editable library override), 'system' (a system override from a hierarchy override of its
    collection) or 'linked_action' (a local armature playing the linked 'Walk')."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 24
    if kind == "linked_action":
        ob = edit_armature(bpy, "Hero", humanoid_bones())
        for pb in ob.pose.bones:
            pb.rotation_mode = "QUATERNION"
        walk = _link(bpy, lib, actions=["Walk"]).actions[0]
        ob.animation_data_create().action = walk
    elif kind == "system":
        col = _link(bpy, lib, collections=["HeroRig"]).collections[0]
        inst = bpy.data.objects.new("HeroRig", None)
        inst.instance_type, inst.instance_collection = "COLLECTION", col
        scene.collection.objects.link(inst)
        col.override_hierarchy_create(scene, bpy.context.view_layer, reference=inst)
        ob = next(o for o in scene.objects if o.type == "ARMATURE")
        assert ob.override_library is not None and ob.override_library.is_system_override
    else:
        linked = _link(bpy, lib, objects=["Hero"]).objects[0]
        scene.collection.objects.link(linked)
        ob = linked if kind == "linked" else linked.override_create(remap_local_usages=True)
        assert (ob.library is not None) == (kind == "linked")
    bpy.context.view_layer.update()
    _local_wave(bpy, ob)
    path = folder / f"shot_{kind}.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def make_nla_file(bpy, folder, tweak):
    """A local armature whose 'Walk' is only in an NLA strip (no active action), or being tweaked."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = 24
    ob = edit_armature(bpy, "Hero", humanoid_bones())
    walk = animate_randomly(bpy, ob, np.random.default_rng(1), frames=np.arange(1, 30), scale_sigma=0.0,
                            action_name="Walk", with_location=False,
                            modes={pb.name: "QUATERNION" for pb in ob.pose.bones})
    _local_wave(bpy, ob)
    ad = ob.animation_data
    track = ad.nla_tracks.new()
    track.name = "Moves"
    strip = track.strips.new("Walk", 1, walk)
    ad.action = None
    if tweak:
        strip.select = True
        ad.nla_tracks.active = track
        ad.use_tweak_mode = True
        assert ad.use_tweak_mode and ad.action == walk
    path = folder / ("nla_tweak.blend" if tweak else "nla_only.blend")
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The library, the shots and the NLA files, made once (on this Blender: 5.0 files do not open in 4.2)."""
    if _bpy is None:
        pytest.skip("the bpy module is not installed in this Python (run scripts/setup.sh)")
    folder = tmp_path_factory.mktemp("linked")
    lib = make_library(_bpy, folder)
    out = {"lib": lib}
    for kind in ("linked", "override", "system", "linked_action"):
        out[kind] = make_shot(_bpy, folder, lib, kind)
    out["nla_only"] = make_nla_file(_bpy, folder, tweak=False)
    out["nla_tweak"] = make_nla_file(_bpy, folder, tweak=True)
    _bpy.ops.wm.read_factory_settings(use_empty=True)
    return out


# ------------------------------------------------------------------------------------------- helpers

def cli(*args):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "addon.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=REPO, timeout=300)


def open_file(bpy, path):
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    return rig(bpy)


def rig(bpy):
    """The armature the scene shows (the override, not its linked original)."""
    arms = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    return next((o for o in arms if o.override_library is not None), arms[0])


def played(bpy, ob, frames=FRAMES):
    """(F, J, 4, 4) pose_bone.matrix as Blender plays ``frames``."""
    out = []
    for f in frames:
        bpy.context.scene.frame_set(f)
        out.append([np.array(pb.matrix) for pb in ob.pose.bones])
    return np.array(out)


def state(bpy):
    """What a refused edit must leave as it was: the actions, every armature's action, the scene's rate."""
    sc = bpy.context.scene
    return (sorted(a.name_full for a in bpy.data.actions),
            sorted((o.name_full, o.animation_data.action.name_full if o.animation_data and o.animation_data.action
                    else None) for o in bpy.data.objects if o.type == "ARMATURE"),
            (sc.render.fps, sc.render.fps_base, sc.frame_start, sc.frame_end))


def select(bpy, ob):
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)


def assert_result_plays(bpy, ob, edit, before):
    """``ob`` plays a new local result of ``edit`` that differs from what it played ``before``."""
    from addon.blender import write
    action = ob.animation_data.action
    assert action.library is None and write.is_result(action) and action[write.RESULT_KEY] == edit
    now = played(bpy, ob)
    assert np.abs(now - before).max() > 1e-3, "the file still plays the source"
    return now


# ------------------------------------------------------------------------------------------- what sticks

STICKS = pytest.mark.parametrize("kind", ["override", "system", "linked_action"])
EACH_EDIT = pytest.mark.parametrize("edit, cli_args, operator, props", EDITS, ids=[e[0] for e in EDITS])


@STICKS
@EACH_EDIT
def test_operator_on_an_override_or_a_linked_action_sticks_after_save_and_reload(bpy, addon, files, tmp_path, kind,
                                                                                 edit, cli_args, operator, props):
    ob = open_file(bpy, files[kind])
    source = played(bpy, ob)
    select(bpy, ob)
    assert getattr(bpy.ops.motion, operator)(**props) == {"FINISHED"}
    name = ob.animation_data.action.name
    in_memory = assert_result_plays(bpy, ob, edit, source)
    saved = tmp_path / "operator.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    ob = open_file(bpy, saved)
    assert ob.animation_data.action.name == name
    np.testing.assert_allclose(assert_result_plays(bpy, ob, edit, source), in_memory, atol=1e-6)
    if edit == "resample":      # 24 to 12 fps: result frame k plays the source's frame 2k - 1
        assert bpy.context.scene.render.fps == 12
        ob_src = open_file(bpy, files[kind])
        np.testing.assert_allclose(in_memory, played(bpy, ob_src, [2 * f - 1 for f in FRAMES]), atol=1e-5)


@pytest.mark.slow          # a CLI subprocess: one bpy start-up
@pytest.mark.bpy_module
@STICKS
@EACH_EDIT
def test_cli_on_an_override_or_a_linked_action_sticks(bpy, files, tmp_path, kind, edit, cli_args, operator, props):
    """The CLI's saved output plays the result: the same poses as the same edit run here on the same file."""
    from tests.builders import run_edit
    ob = open_file(bpy, files[kind])
    source = played(bpy, ob)
    options = {"resample": {"fps": 12.0}, "freeze": {"bones": ("LeftArm",), "value": "rest"},
               "splice": {"upper_action": "Wave"},
               "transition": {"to_action": "Wave", "cut": (10.0, 5.0), "blend": 4.0}}[edit]
    name = run_edit(edit, ob, **options).action.name
    expected = played(bpy, ob)
    out = tmp_path / "cli.blend"
    proc = cli(edit, files[kind], *cli_args, "-o", out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    ob = open_file(bpy, out)
    assert ob.animation_data.action.name == name
    np.testing.assert_allclose(assert_result_plays(bpy, ob, edit, source), expected, atol=1e-6)


def test_info_and_armature_choice_tell_a_linked_rig_from_its_override(bpy, files):
    from addon.blender import files as files_io
    from addon.blender.describe import describe_file
    open_file(bpy, files["override"])
    data = describe_file(str(files["override"]))
    names = sorted((a["name"], a["origin"]) for a in data["armatures"])
    assert names == [("Hero", "library override from //lib.blend"), ("Hero [lib.blend]", "linked from //lib.blend")]
    # The override stands in for its linked original: it is the one picked, and by name.
    ob = files_io.pick_armature()
    assert ob.override_library is not None
    assert files_io.pick_armature("Hero") == ob
    assert files_io.pick_armature("Hero [lib.blend]").library is not None
    # Two armatures that are both candidates are listed apart.
    local = edit_armature(bpy, "Hero.001", humanoid_bones())
    local.name = "Hero"         # a local 'Hero' next to the linked one (the override was renamed)
    with pytest.raises(Exception) as info:
        files_io.pick_armature()
    text = str(info.value)
    assert "Hero [lib.blend] (linked from //lib.blend)" in text and "--armature" in text


@pytest.mark.slow
@pytest.mark.bpy_module
def test_cli_info_tells_a_linked_rig_from_its_override(files):
    proc = cli("info", files["override"])
    assert proc.returncode == 0, proc.stderr
    assert "armature 'Hero' (library override from //lib.blend)" in proc.stdout
    assert "armature 'Hero [lib.blend]' (linked from //lib.blend)" in proc.stdout
    assert "action 'Walk [lib.blend]' (linked from //lib.blend)" in proc.stdout


# ------------------------------------------------------------------------------------------- refused

LINKED = "is linked from //lib.blend: make it local (Object > Relations > Make Local) or add a library override"
TWEAK = "is in NLA tweak mode (editing strip 'Walk' of track 'Moves'): exit tweak mode first (Tab in the NLA editor)"


@pytest.mark.parametrize("edit, cli_args, operator, props", EDITS, ids=[e[0] for e in EDITS])
@pytest.mark.parametrize("kind, message", [("linked", LINKED), ("nla_tweak", TWEAK)], ids=["linked", "tweak"])
def test_linked_armature_and_tweak_mode_are_refused_and_change_nothing(bpy, addon, files, kind, message, edit,
                                                                       cli_args, operator, props):
    from addon.blender.edits import edit_named
    from addon.core.errors import InputError
    ob = open_file(bpy, files[kind])
    select(bpy, ob)
    before = state(bpy)
    # The operator's poll says why (headless Blender raises it as the RuntimeError's text).
    with pytest.raises(RuntimeError, match=re.escape("Armature 'Hero' " + message)):
        getattr(bpy.ops.motion, operator)(**props)
    assert not getattr(bpy.ops.motion, operator).poll()
    # The edit itself (what the CLI and the batch run), even with every option valid.
    e = edit_named(edit)
    options = {"resample": {"fps": 12.0, "set_scene": True}, "freeze": {"bones": ("LeftArm",), "value": "rest"},
               "splice": {"upper_action": "Wave"}, "transition": {"to_action": "Wave", "set_scene": True}}[edit]
    with pytest.raises(InputError, match=re.escape("armature 'Hero' " + message)):
        e(ob, e.options(**options))
    assert state(bpy) == before


def test_exiting_tweak_mode_then_editing_the_strips_action_sticks(bpy, addon, files, tmp_path):
    """After Tab (tweak mode off) the armature has no active action: the message names the strip's action;
    editing it (chosen by name) assigns the result over the NLA, and that is what plays after reloading."""
    from addon.blender.edits import edit_named
    from addon.core.errors import InputError
    ob = open_file(bpy, files["nla_tweak"])
    ob.animation_data.use_tweak_mode = False
    assert ob.animation_data.action is None
    source = played(bpy, ob, [2 * f - 1 for f in FRAMES])
    e = edit_named("resample")
    with pytest.raises(InputError, match=r"has no active action: its motion is in NLA strips \(Walk\)"):
        e(ob, e.options(fps=12.0))
    result = e(ob, e.options(action="Walk", fps=12.0))
    assert any("NLA strips" in w for w in result.warnings)
    saved = tmp_path / "after_tweak.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    ob = open_file(bpy, saved)
    assert ob.animation_data.action.name == "Walk_12fps" and not ob.animation_data.use_tweak_mode
    np.testing.assert_allclose(played(bpy, ob), source, atol=1e-5)


def test_nla_only_is_a_clear_message_everywhere(bpy, addon, files):
    from addon.blender.edits import edit_named
    from addon.core.errors import InputError
    ob = open_file(bpy, files["nla_only"])
    select(bpy, ob)
    before = state(bpy)
    message = "has no active action: its motion is in NLA strips (Walk); choose one of their actions"
    for edit, _args, operator, props in EDITS:
        e = edit_named(edit)
        options = {"freeze": {"bones": ("LeftArm",), "value": "rest"}, "splice": {"upper_action": "Wave"},
                   "transition": {"to_action": "Wave"}, "resample": {"fps": 12.0}}[edit]
        with pytest.raises(InputError) as info:
            e(ob, e.options(**options))
        assert message in str(info.value), (edit, str(info.value))
        with pytest.raises(RuntimeError) as info:
            getattr(bpy.ops.motion, operator)(**props)
        assert "Traceback" not in str(info.value) and message in str(info.value), (operator, str(info.value))
    assert state(bpy) == before
