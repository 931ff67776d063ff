"""The numpy BVH import (addon.blender.bvh) against Blender's own operator, import_anim.bvh.

Oracle: the same file imported by ``bpy.ops.import_anim.bvh`` with the same options, and
Blender's evaluation of both (``scene.frame_set`` + ``pose_bone.matrix``). Files: every BVH of
../shared/mocap and seeded generated ones (every channel order, position channels on every
joint, rests along X, zero-length and childless joints, duplicate names, names with spaces,
CRLF, numbers past the declared channels).
"""
import numpy as np
import pytest

from tests.builders import blender_pose_matrices, rotation_angle
from tests.conftest import CMU_METRES, SHARED_MOCAP

BVH_FILES = sorted(p.name for p in SHARED_MOCAP.glob("*.bvh")) or ["cmu_12_01_walk.bvh"]
ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
# Blender computes the keys in single precision, numpy in double: on a millimetre-long finger
# bone (CMU 131_01 at metre scale) the rest rotation is off orthonormal by 1e-4 and the keys
# differ by up to 4e-5 rad; everywhere else by about 1e-6.
ROTATION_TOL = 1e-4


def _import(bpy, path, scale, fast, rotate_mode="NATIVE", update_scene=True):
    from addon.blender import bvh
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if fast:
        ob = bvh.import_motion(path, scale, rotate_mode, update_scene)
        assert ob is not None, "the fast path declined the file"
        return ob
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=scale, rotate_mode=rotate_mode,
                            update_scene_fps=update_scene, update_scene_duration=update_scene)
    return bpy.context.object


def _snapshot(bpy, ob):
    from addon.blender import compat
    bones = {b.name: dict(parent=b.parent.name if b.parent else None, connect=b.use_connect,
                          matrix=np.array(b.matrix_local), head=np.array(b.head_local),
                          tail=np.array(b.tail_local)) for b in ob.data.bones}
    curves = {}
    for fc in compat.all_fcurves(ob.animation_data.action):
        kp = fc.keyframe_points
        co, handles = np.zeros(2 * len(kp), np.float32), np.zeros(2 * len(kp), np.float32)
        interp = np.zeros(len(kp), np.int32)
        kp.foreach_get("co", co)
        kp.foreach_get("handle_right", handles)
        kp.foreach_get("interpolation", interp)
        curves[(fc.data_path, fc.array_index)] = dict(co=co.reshape(-1, 2), handles=handles, interp=interp,
                                                      group=fc.group.name, extrapolation=fc.extrapolation)
    sc = bpy.context.scene
    frames = [1, max(1, len(next(iter(curves.values()))["co"]) // 2), len(next(iter(curves.values()))["co"])]
    return dict(bones=bones, modes={p.name: p.rotation_mode for p in ob.pose.bones}, curves=curves,
                scene=(sc.render.fps, sc.render.fps_base, sc.frame_start, sc.frame_end, sc.frame_current),
                object=(ob.name, ob.animation_data.action.name, tuple(ob.users_collection[0].name for _ in [0]),
                        ob.select_get(), bpy.context.view_layer.objects.active == ob),
                matrix_world=np.array(ob.matrix_world), slot=_slot(ob),
                pose=blender_pose_matrices(bpy, ob, np.array(frames, float)))


def _slot(ob):
    slot = getattr(ob.animation_data, "action_slot", None)
    return None if slot is None else slot.identifier


def _assert_same_import(want, got, size):
    assert got["bones"].keys() == want["bones"].keys()
    for name, w in want["bones"].items():
        g = got["bones"][name]
        assert (g["parent"], g["connect"]) == (w["parent"], w["connect"]), name
        for key in ("head", "tail"):
            np.testing.assert_allclose(g[key], w[key], atol=1e-6 * size, err_msg=name)
        np.testing.assert_allclose(g["matrix"][:3, :3], w["matrix"][:3, :3], atol=1e-6, err_msg=name)
    assert got["modes"] == want["modes"]
    assert got["curves"].keys() == want["curves"].keys()
    for key, w in want["curves"].items():
        g = got["curves"][key]
        np.testing.assert_array_equal(g["co"][:, 0], w["co"][:, 0], err_msg=str(key))
        tol = ROTATION_TOL if "rotation" in key[0] else 1e-6 * max(size, np.abs(w["co"][:, 1]).max())
        np.testing.assert_allclose(g["co"][:, 1], w["co"][:, 1], atol=tol, err_msg=str(key))
        np.testing.assert_array_equal(g["handles"], w["handles"], err_msg=str(key))
        np.testing.assert_array_equal(g["interp"], w["interp"], err_msg=str(key))
        assert (g["group"], g["extrapolation"]) == (w["group"], w["extrapolation"]), key
    assert got["scene"] == want["scene"]
    assert got["object"] == want["object"] and got["slot"] == want["slot"]
    np.testing.assert_allclose(got["matrix_world"], want["matrix_world"], atol=1e-7)
    # Blender's evaluation of both imports: the same pose.
    assert rotation_angle(got["pose"][..., :3, :3], want["pose"][..., :3, :3]).max() < ROTATION_TOL
    reach = max(size, np.abs(want["pose"][..., :3, 3]).max())
    np.testing.assert_allclose(got["pose"][..., :3, 3], want["pose"][..., :3, 3], atol=1e-6 * reach)


def _size(snapshot):
    heads = np.array([b["head"] for b in snapshot["bones"].values()])
    return max(1e-3, float(np.ptp(heads, axis=0).max()))


@pytest.mark.slow
@pytest.mark.parametrize("scale", [1.0, CMU_METRES])
@pytest.mark.parametrize("name", BVH_FILES)
def test_real_mocap_imports_as_blenders_operator_does(bpy, mocap_dir, name, scale):
    want = _snapshot(bpy, _import(bpy, mocap_dir / name, scale, fast=False))
    got = _snapshot(bpy, _import(bpy, mocap_dir / name, scale, fast=True))
    _assert_same_import(want, got, _size(want))


# --------------------------------------------------------------------------- generated files

def _joint_lines(rng, names, depth_limit, options):
    """The HIERARCHY part of a random skeleton and its channel count."""
    lines, count = [], [0]
    axis = np.array([1.0, 0.0, 0.0]) if options["along_x"] else np.array([0.0, 1.0, 0.0])

    def channels(is_root):
        order = rng.choice(ORDERS) if options["orders"] == "mixed" else options["orders"]
        rot = [f"{a}rotation" for a in order]
        pos = ["Xposition", "Yposition", "Zposition"]
        if rng.random() < 0.3:
            pos = list(rng.permutation(pos))
        use_pos = is_root or options["positions_everywhere"]
        if not is_root and options["no_rotation_share"] and rng.random() < options["no_rotation_share"]:
            rot = []
        chans = (pos + rot if rng.random() < 0.5 else rot + pos) if use_pos else rot
        count[0] += len(chans)
        return f"CHANNELS {len(chans)} {' '.join(chans)}"

    def joint(depth, is_root):
        name = names.pop()
        offset = np.zeros(3) if (not is_root and rng.random() < options["zero_share"]) \
            else axis * rng.uniform(2, 20) + rng.normal(0, 3, 3)
        if is_root:
            offset = rng.normal(0, 5, 3)
        ind = "  " * depth
        lines.append(f"{ind}{'ROOT' if is_root else 'JOINT'} {name}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {offset[0]:.6f} {offset[1]:.6f} {offset[2]:.6f}")
        lines.append(f"{ind}  {channels(is_root)}")
        n_children = 0 if depth >= depth_limit or not names else int(rng.integers(0, 4))
        for _ in range(n_children):
            if names:
                joint(depth + 1, False)
        if n_children == 0 and rng.random() > options["childless_share"]:
            tip = axis * rng.uniform(1, 5)
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET {tip[0]:.6f} {tip[1]:.6f} {tip[2]:.6f}")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    joint(0, True)
    return lines, count[0]


def generated_bvh(seed, **overrides):
    """A seeded random BVH file's text."""
    rng = np.random.default_rng(seed)
    options = dict(orders="mixed", positions_everywhere=rng.random() < 0.4, along_x=rng.random() < 0.3,
                   zero_share=0.15, childless_share=0.2, no_rotation_share=0.1, duplicate=rng.random() < 0.3,
                   spaces=rng.random() < 0.3, crlf=rng.random() < 0.4, extra=rng.random() < 0.2,
                   frames=int(rng.integers(2, 60)), fps=float(rng.choice([24, 30, 60, 120, 240, 29.97])))
    options.update(overrides)
    n = int(rng.integers(3, 25))
    names = [f"j{i}" for i in range(n)]
    if options["duplicate"]:
        names[1] = names[2] = "Twin"
    if options["spaces"]:
        names[0] = "Left Upper Arm"
    names.reverse()
    lines, columns = _joint_lines(rng, names, depth_limit=6, options=options)
    motion = rng.normal(0, 40, (options["frames"], columns + (3 if options["extra"] else 0)))
    rows = [" ".join(f"{v:.5f}" for v in row) for row in motion]
    text = "\n".join(["HIERARCHY", *lines, "MOTION", f"Frames: {options['frames']}",
                      f"Frame Time: {1.0 / options['fps']:.8f}", *rows]) + "\n"
    return text.replace("\n", "\r\n") if options["crlf"] else text


SEEDS = list(range(24))


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_files_import_as_blenders_operator_does(bpy, tmp_path, seed):
    path = tmp_path / f"gen_{seed}.bvh"
    path.write_bytes(generated_bvh(seed).encode())
    scale = [1.0, 0.01, CMU_METRES][seed % 3]
    want = _snapshot(bpy, _import(bpy, path, scale, fast=False))
    got = _snapshot(bpy, _import(bpy, path, scale, fast=True))
    _assert_same_import(want, got, _size(want))


@pytest.mark.parametrize("mode", ORDERS)
def test_fixed_euler_modes_import_as_blenders_operator_does(bpy, tmp_path, mode):
    path = tmp_path / "gen.bvh"
    path.write_text(generated_bvh(100 + ORDERS.index(mode)))
    want = _snapshot(bpy, _import(bpy, path, 1.0, fast=False, rotate_mode=mode))
    got = _snapshot(bpy, _import(bpy, path, 1.0, fast=True, rotate_mode=mode))
    _assert_same_import(want, got, _size(want))


def test_second_import_into_a_scene_keeps_it(bpy, tmp_path, mocap_dir):
    """update_scene=False into a scene that has a rig already: as the operator, scene untouched."""
    from addon.blender import bvh
    snapshots = []
    for fast in (False, True):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.import_anim.bvh(filepath=str(mocap_dir / "cmu_12_01_walk.bvh"), update_scene_fps=True,
                                update_scene_duration=True)
        bpy.context.scene.frame_set(17)
        if fast:
            ob = bvh.import_motion(mocap_dir / "02_01.bvh", 1.0, "NATIVE", update_scene=False)
        else:
            bpy.ops.import_anim.bvh(filepath=str(mocap_dir / "02_01.bvh"), update_scene_fps=False,
                                    update_scene_duration=False)
            ob = bpy.context.object
        snapshots.append(_snapshot(bpy, ob))
        assert len([o for o in bpy.data.objects if o.type == "ARMATURE"]) == 2
    _assert_same_import(snapshots[0], snapshots[1], _size(snapshots[0]))
    assert snapshots[1]["scene"][-1] == 17


def _partial_rotation_file():
    text = generated_bvh(7, orders="XYZ", no_rotation_share=0.0, crlf=False)
    return text.replace("Xrotation Yrotation Zrotation", "Yrotation Zrotation", 1).replace(
        "CHANNELS 6", "CHANNELS 5", 1)


@pytest.mark.parametrize("case", ["quaternion", "partial rotation", "ragged rows", "no rows", "words in rows"])
def test_files_the_fast_path_leaves_to_blender(bpy, tmp_path, case):
    """These files go to Blender's operator: import_motion declines them and changes nothing,
    and files.import_bvh gives what the operator gives (Blender refuses two rotation channels)."""
    from addon.blender import bvh
    from addon.blender.files import import_bvh
    text = generated_bvh(5, crlf=False, extra=False)
    head, _, rows = text.partition("Frame Time:")
    rows_lines = rows.splitlines()
    mode = "NATIVE"
    if case == "quaternion":
        mode = "QUATERNION"
    elif case == "partial rotation":
        text = _partial_rotation_file()
    elif case == "ragged rows":
        text = head + "Frame Time:" + "\n".join(rows_lines[:3] + [rows_lines[3] + " 1.0"] + rows_lines[4:]) + "\n"
    elif case == "no rows":
        text = head + "Frame Time:" + rows_lines[0] + "\n"
    else:
        text = head + "Frame Time:" + "\n".join(rows_lines[:3] + [rows_lines[3].replace(" ", " x ", 1)]) + "\n"
    path = tmp_path / "declined.bvh"
    path.write_text(text)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bvh.import_motion(path, 1.0, mode) is None
    assert len(bpy.data.objects) == 0 and len(bpy.data.actions) == 0
    if case == "partial rotation":
        from addon.core.errors import InputError
        with pytest.raises(InputError, match="cannot import declined.bvh"):
            import_bvh(path, 1.0)
    if case == "quaternion":
        want = _snapshot(bpy, _import(bpy, path, 1.0, fast=False, rotate_mode=mode))
        bpy.ops.wm.read_factory_settings(use_empty=True)
        got = _snapshot(bpy, import_bvh(path, 1.0, rotate_mode=mode))
        _assert_same_import(want, got, _size(want))
