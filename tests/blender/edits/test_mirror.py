"""The mirror edit against Blender's own evaluation: Copy Pose + Paste X-Flipped frame by frame, pose
matrices after scene.frame_set, on generated rigs (rolls, Y-up FBX-like objects, every rotation mode,
naming conventions, Mixamo names) and on CMU BVH takes."""
import numpy as np
import pytest

from tests.blender.test_mirror_core import SIDES, paste_flipped
from tests.builders import (ROTATION_MODES, animate_randomly, blender_pose_matrices, edit_armature, make_y_up,
                            run_edit)

S = np.diag([-1.0, 1.0, 1.0, 1.0])
NAMINGS = {"dot": lambda n, s: f"{n}.{s}", "underscore": lambda n, s: f"{n}_{s.lower()}",
           "prefix": lambda n, s: f"{s.lower()}_{n}", "words": lambda n, s: ("Left" if s == "L" else "Right") + n,
           "mixamo": lambda n, s: "mixamorig:" + ("Left" if s == "L" else "Right") + n}


def rig(bpy, naming="dot", y_up=False):
    """A symmetric rig: centre bones in the X = 0 plane with no roll, each right bone the left one
    reflected with its roll negated (as Blender's Symmetrize makes it)."""
    name = NAMINGS[naming]
    bones = [("Hips", None, (0, 0, 1), (0, 0, 1.1), 0.0, False),
             ("Spine", "Hips", (0, 0, 1.1), (0, 0.02, 1.5), 0.0, False)]
    for bone, head, tail, roll, parent in SIDES:
        for side, x in (("L", 1), ("R", -1)):
            p = parent if parent in ("Spine", "Hips") else name(parent, side)
            bones.append((name(bone, side), p, (x * head[0], head[1], head[2]), (x * tail[0], tail[1], tail[2]),
                          x * roll, False))
    ob = edit_armature(bpy, "Rig", bones)
    return ob


def animate(bpy, ob, seed, frames, same_modes=True, scale_sigma=0.1):
    """Random keys; each pair shares a rotation mode when ``same_modes`` (Blender's paste needs it)."""
    rng = np.random.default_rng(seed)
    modes = {}
    for pb in ob.pose.bones:
        modes[pb.name] = ROTATION_MODES[rng.integers(len(ROTATION_MODES))]
    if same_modes:
        for pb in ob.pose.bones:
            other = bpy.utils.flip_name(pb.name)
            if other in modes and other < pb.name:
                modes[pb.name] = modes[other]
    return animate_randomly(bpy, ob, rng, frames, modes=modes, scale_sigma=scale_sigma)


def partners(ob, result):
    """Pose-bone index of each bone's partner, from the result's own pairs."""
    names = [pb.name for pb in ob.pose.bones]
    out = list(range(len(names)))
    for a, b in result.details.pairs:
        out[names.index(a)], out[names.index(b)] = names.index(b), names.index(a)
    return np.array(out)


def size_of(poses):
    return float(np.ptp(poses[..., :3, 3].reshape(-1, 3), axis=0).max())


@pytest.mark.parametrize("seed,y_up", [(1, False), (2, True), (3, False)])
def test_every_frame_equals_paste_x_flipped(bpy, seed, y_up):
    ob = rig(bpy)
    frames = np.arange(1, 9)
    action = animate(bpy, ob, seed, frames)
    if y_up:
        make_y_up(bpy, ob)
    theirs = paste_flipped(bpy, ob, frames)             # leaves the pasted pose keyed nowhere: replayed below
    ob.animation_data.action = action
    result = run_edit("mirror", ob)
    assert result.details.asymmetric == {} and result.details.unpaired == []
    assert len(result.details.pairs) == 4 and result.details.centre == ["Hips", "Spine"]
    ours = blender_pose_matrices(bpy, ob, frames)
    assert np.abs(ours[..., :3, 3] - theirs[..., :3, 3]).max() <= 1e-5 * size_of(theirs)
    assert np.abs(ours[..., :3, :3] - theirs[..., :3, :3]).max() <= 1e-5


@pytest.mark.parametrize("naming", sorted(NAMINGS))
def test_each_naming_mirrors_the_pose_matrices(bpy, naming):
    """Pairs in different rotation modes (no Blender paste to compare with): each bone's played matrix is its
    partner's of the source reflected, S M S, every rotation channel in the bone's own mode."""
    ob = rig(bpy, naming)
    frames = np.arange(1, 7)
    animate(bpy, ob, 10 + len(naming), frames, same_modes=False)
    modes = {pb.name: pb.rotation_mode for pb in ob.pose.bones}
    source = blender_pose_matrices(bpy, ob, frames)
    result = run_edit("mirror", ob)
    assert len(result.details.pairs) == 4, result.details
    ours = blender_pose_matrices(bpy, ob, frames)
    want = S @ source[:, partners(ob, result)] @ S
    assert np.abs(ours[..., :3, 3] - want[..., :3, 3]).max() <= 1e-5 * size_of(want)
    assert np.abs(ours[..., :3, :3] - want[..., :3, :3]).max() <= 1e-5
    from addon.blender import compat
    props = {fc.data_path.split('"].')[-1] for fc in compat.channels_for(ob, result.action).fcurves
             if fc.data_path.startswith(f'pose.bones["{result.details.pairs[0][1]}"]')}
    mode = modes[result.details.pairs[0][1]]
    assert {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler") in props


@pytest.mark.parametrize("y_up", [False, True])
def test_mirroring_twice_gives_the_original(bpy, y_up):
    ob = rig(bpy, "words")
    frames = np.arange(1, 9)
    animate(bpy, ob, 4, frames, same_modes=False)
    if y_up:
        make_y_up(bpy, ob)
    source = blender_pose_matrices(bpy, ob, frames)
    run_edit("mirror", ob)
    run_edit("mirror", ob)
    twice = blender_pose_matrices(bpy, ob, frames)
    assert np.abs(twice[..., :3, 3] - source[..., :3, 3]).max() <= 1e-6 * size_of(source)
    assert np.abs(twice[..., :3, :3] - source[..., :3, :3]).max() <= 1e-6


@pytest.mark.parametrize("axis", ["y", "z"])
def test_other_axes_reflect_across_their_plane(bpy, axis):
    """A rig symmetric across the armature's Y (or Z) plane, as Symmetrize would make it across that plane:
    the centre bone's X axis along the plane's normal, LegB = S LegA T (T: the bone's X flipped). Each bone
    plays S M T of its partner's played matrix (names A/B: mapped by hand)."""
    from mathutils import Matrix
    i = "xyz".index(axis)
    s = np.eye(4)
    s[i, i] = -1
    t = np.diag([-1.0, 1.0, 1.0, 1.0])
    centre = np.eye(4)
    normal, along = np.eye(3)[i], np.eye(3)[(i + 1) % 3]
    centre[:3, 0], centre[:3, 1], centre[:3, 2] = normal, along, np.cross(normal, along)
    legs = {"LegA": Matrix.Rotation(0.7, 4, "X") @ Matrix.Rotation(0.4, 4, "Z")}
    legs["LegA"].translation = (0.2, 0.3, 0.1)
    legs["LegB"] = Matrix((s @ np.array(legs["LegA"]) @ t).tolist())
    ob = edit_armature(bpy, "Table", [("Root", None, (0, 0, 0), (0, 0, 1), 0.0, False),
                                      ("LegA", "Root", (0, 0, 2), (0, 0, 3), 0.0, False),
                                      ("LegB", "Root", (0, 0, 2), (0, 0, 3), 0.0, False)])
    with bpy.context.temp_override(active_object=ob, object=ob):
        bpy.ops.object.mode_set(mode="EDIT")
        ob.data.edit_bones["Root"].matrix = Matrix(centre.tolist())
        for name, m in legs.items():
            ob.data.edit_bones[name].matrix = m
        bpy.ops.object.mode_set(mode="OBJECT")
    frames = np.arange(1, 6)
    rng = np.random.default_rng(3)
    animate_randomly(bpy, ob, rng, frames, modes={"Root": "QUATERNION", "LegA": "XYZ", "LegB": "QUATERNION"},
                     scale_sigma=0.0)
    source = blender_pose_matrices(bpy, ob, frames)
    result = run_edit("mirror", ob, bone_map="LegA:LegB", axis=axis)
    assert result.details.pairs == [["LegA", "LegB"]] and result.details.asymmetric == {}
    ours = blender_pose_matrices(bpy, ob, frames)
    names = [b.name for b in ob.data.bones]
    want = s @ source[:, [names.index(n) for n in ("Root", "LegB", "LegA")]] @ t    # proper: X flipped back
    got = ours[:, [names.index(n) for n in ("Root", "LegA", "LegB")]]
    assert np.abs(got - want).max() <= 1e-5


def test_world_positions_of_left_joints_are_the_right_ones_reflected(bpy):
    """Y-up FBX-like object (rotated 90 degrees about X, scale 0.01): world positions, reflected across the
    armature's X plane in world space, with Mixamo names."""
    ob = rig(bpy, "mixamo")
    frames = np.arange(1, 7)
    animate(bpy, ob, 8, frames, same_modes=False)
    make_y_up(bpy, ob)
    mw = np.array(ob.matrix_world)
    world = lambda poses: poses[..., :3, 3] @ mw[:3, :3].T + mw[:3, 3]        # noqa: E731
    source = world(blender_pose_matrices(bpy, ob, frames))
    result = run_edit("mirror", ob)
    assert ["mixamorig:LeftArm", "mixamorig:RightArm"] in result.details.pairs
    ours = world(blender_pose_matrices(bpy, ob, frames))
    reflect = mw @ S @ np.linalg.inv(mw)                   # the armature's X plane, in world space
    want = source[:, partners(ob, result)] @ reflect[:3, :3].T + reflect[:3, 3]
    size = float(np.ptp(source.reshape(-1, 3), axis=0).max())
    assert np.abs(ours - want).max() <= 1e-5 * size


def test_the_source_is_untouched_and_other_curves_stay(bpy):
    from addon.blender import compat
    from tests.builders import curves_by_path, key_curve
    ob = rig(bpy)
    frames = np.arange(1, 6)
    action = animate(bpy, ob, 5, frames)
    key_curve(bpy, compat.channels_for(ob, action), ob, '["prop"]', 0, "", frames, np.arange(5.0))
    before = curves_by_path(ob, action)
    result = run_edit("mirror", ob)
    assert result.action is not action and ob.animation_data.action is result.action
    after = curves_by_path(ob, action)
    assert before.keys() == after.keys() and all(np.array_equal(before[k], after[k]) for k in before)
    assert np.array_equal(curves_by_path(ob, result.action)[('["prop"]', 0)], before[('["prop"]', 0)])


def test_asymmetric_rest_and_unpaired_bones_are_named(bpy):
    ob = rig(bpy)
    with bpy.context.temp_override(active_object=ob, object=ob):
        bpy.ops.object.mode_set(mode="EDIT")
        ob.data.edit_bones["Hand.R"].roll += 0.2
        extra = ob.data.edit_bones.new("Ear.L")
        extra.head, extra.tail, extra.parent = (0.05, 0, 1.5), (0.08, 0, 1.55), ob.data.edit_bones["Spine"]
        bpy.ops.object.mode_set(mode="OBJECT")
    animate(bpy, ob, 6, np.arange(1, 5))
    result = run_edit("mirror", ob)
    assert set(result.details.asymmetric) >= {"Hand.L", "Hand.R"}
    assert result.details.unpaired == ["Ear.L"]
    text = " ".join(result.warnings)
    assert "Hand.L" in text and "Hand.R" in text and "Ear.L" in text


@pytest.mark.parametrize("y_up", [False, True])
def test_rolls_that_differ_still_put_every_joint_where_its_partner_was_reflected(bpy, y_up):
    """Rolls are not mirrored (the rest is asymmetric, named in the warning) but the heads and tails are:
    each joint's motion from its rest is mirrored, so world positions are still the partner's reflected."""
    ob = rig(bpy, "underscore")
    with bpy.context.temp_override(active_object=ob, object=ob):
        bpy.ops.object.mode_set(mode="EDIT")
        ob.data.edit_bones["Arm_r"].roll += 0.4
        ob.data.edit_bones["Hand_r"].roll -= 1.0
        ob.data.edit_bones["Thigh_l"].roll += 0.3
        bpy.ops.object.mode_set(mode="OBJECT")
    frames = np.arange(1, 7)
    animate(bpy, ob, 9, frames, same_modes=False, scale_sigma=0.0)
    if y_up:
        make_y_up(bpy, ob)
    source = blender_pose_matrices(bpy, ob, frames)
    result = run_edit("mirror", ob)
    assert {"Arm_l", "Arm_r", "Hand_l", "Hand_r", "Thigh_l", "Thigh_r"} == set(result.details.asymmetric)
    ours = blender_pose_matrices(bpy, ob, frames)
    want = (S @ source[:, partners(ob, result)] @ S)[..., :3, 3]
    assert np.abs(ours[..., :3, 3] - want).max() <= 1e-5 * size_of(source)


def test_an_asymmetric_rest_mirrors_to_its_rest(bpy):
    """On a rest that is not symmetric, mirroring twice is exact (bones scaled evenly: a non-uniform scale
    along one bone's axes is no scale along a differently turned partner's)."""
    ob = rig(bpy)
    with bpy.context.temp_override(active_object=ob, object=ob):
        bpy.ops.object.mode_set(mode="EDIT")
        ob.data.edit_bones["Arm.R"].roll += 0.3
        ob.data.edit_bones["Arm.R"].tail.z += 0.05
        bpy.ops.object.mode_set(mode="OBJECT")
    frames = np.arange(1, 6)
    animate(bpy, ob, 7, frames, same_modes=False, scale_sigma=0.0)
    source = blender_pose_matrices(bpy, ob, frames)
    run_edit("mirror", ob)
    run_edit("mirror", ob)
    twice = blender_pose_matrices(bpy, ob, frames)
    assert np.abs(twice - source).max() <= 1e-5


def symmetrize_rest(bpy, ob):
    """Make the armature's rest symmetric across X by hand, through edit bones: centre bones into the
    X = 0 plane with no roll, each right bone its left partner reflected with the roll negated."""
    with bpy.context.temp_override(active_object=ob, object=ob):
        bpy.ops.object.mode_set(mode="EDIT")
        bones = ob.data.edit_bones
        right = {}
        for eb in bones:
            other = eb.name.replace("Left", "Right", 1) if eb.name.startswith("Left") else (
                "R" + eb.name[1:] if eb.name[:1] == "L" and eb.name[1:2].isupper() else None)
            if other is not None and other in bones:
                right[other] = eb.name
        for eb in bones:
            if eb.name not in right and eb.name not in right.values():
                eb.head.x = eb.tail.x = 0.0
                eb.roll = 0.0
        for r, l in right.items():
            src, dst = bones[l], bones[r]
            dst.head, dst.tail, dst.roll = (-src.head.x, src.head.y, src.head.z), (-src.tail.x, src.tail.y,
                                                                                 src.tail.z), -src.roll
        bpy.ops.object.mode_set(mode="OBJECT")
    return right


@pytest.mark.parametrize("take", ["cmu_12_01_walk.bvh", "02_01.bvh"])
def test_cmu_takes_every_frame_equal_paste_x_flipped(bpy, mocap_dir, take):
    """Real mocap (CMU names, BVH import's Euler bones) on its rest made symmetric: left joints are where
    the right ones were reflected, twice is the source, and every frame equals Paste X-Flipped."""
    from addon.blender.files import import_bvh
    from tests.conftest import CMU_METRES
    ob = import_bvh(mocap_dir / take, scale=CMU_METRES)
    assert len(symmetrize_rest(bpy, ob)) >= 8
    action = ob.animation_data.action
    frames = np.arange(1, 120, 7)
    source = blender_pose_matrices(bpy, ob, frames)
    size = size_of(source)
    result = run_edit("mirror", ob)         # by name: LHipJoint and RHipJoint pair too
    assert {("LeftUpLeg", "RightUpLeg"), ("LHipJoint", "RHipJoint")} <= {tuple(p) for p in result.details.pairs}
    assert "Hips" in result.details.centre and result.details.asymmetric == {} and result.details.unpaired == []
    ours = blender_pose_matrices(bpy, ob, frames)
    want = (S @ source[:, partners(ob, result)] @ S)[..., :3, 3]
    assert np.abs(ours[..., :3, 3] - want).max() <= 1e-5 * size
    assert result.quality["mirror_error"]["position_max"] <= 1e-5 * size
    run_edit("mirror", ob)
    twice = blender_pose_matrices(bpy, ob, frames)
    assert np.abs(twice[..., :3, 3] - source[..., :3, 3]).max() <= 1e-6 * size
    assert np.abs(twice[..., :3, :3] - source[..., :3, :3]).max() <= 1e-6

    ob.animation_data.action = action
    theirs = paste_flipped(bpy, ob, frames)
    ob.animation_data.action = action
    # Blender's flip_name leaves LHipJoint and LThumb (no separator): the map makes them centre bones as there.
    as_blender = ",".join(f"{n}:{n}" for n in ("LHipJoint", "RHipJoint", "LThumb", "RThumb"))
    result = run_edit("mirror", ob, bone_map=as_blender)
    assert "LHipJoint" in result.details.centre and ["LeftUpLeg", "RightUpLeg"] in result.details.pairs
    # As centre bones off the plane their rests are not symmetric: there (and below) the edit mirrors the
    # motion from the rest (the pose reflected), where Blender copies the channels flipped. The rest agree.
    assert set(result.details.asymmetric) <= {"LHipJoint", "RHipJoint", "LThumb", "RThumb"}
    same = [i for i, pb in enumerate(ob.pose.bones)
            if not {b.name for b in [pb] + list(pb.parent_recursive)} & set(result.details.asymmetric)]
    assert len(same) >= 15
    ours = blender_pose_matrices(bpy, ob, frames)[:, same]
    assert np.abs(ours[..., :3, 3] - theirs[:, same][..., :3, 3]).max() <= 1e-5 * size
    assert np.abs(ours[..., :3, :3] - theirs[:, same][..., :3, :3]).max() <= 1e-5


def test_cmu_as_imported_warns_of_its_rest_and_mirrors_twice_to_itself(bpy, mocap_dir):
    """The imported rest (measured offsets, a spine off the plane) is named, and mirroring twice is exact."""
    from addon.blender.files import import_bvh
    from tests.conftest import CMU_METRES
    ob = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)
    frames = np.arange(1, 120, 7)
    source = blender_pose_matrices(bpy, ob, frames)
    result = run_edit("mirror", ob)
    assert {"LeftUpLeg", "RightUpLeg"} <= set(result.details.asymmetric)
    assert any("not symmetric" in w and "LeftUpLeg" in w for w in result.warnings)
    run_edit("mirror", ob)
    twice = blender_pose_matrices(bpy, ob, frames)
    size = size_of(source)
    assert np.abs(twice[..., :3, 3] - source[..., :3, 3]).max() <= 1e-6 * size
    assert np.abs(twice[..., :3, :3] - source[..., :3, :3]).max() <= 1e-6


def test_a_symmetric_rig_keeps_its_keys_and_plays_mirrored_between_frames(bpy):
    """Bezier keys every 4 frames on a symmetric rig, pairs sharing modes: the result keeps the partner's
    keys (same count, frames and interpolation) and between them plays the partner reflected (sub-frames)."""
    from addon.blender import compat
    ob = rig(bpy, "dot")
    rng = np.random.default_rng(12)
    modes = {}
    for pb in ob.pose.bones:
        modes[pb.name] = modes.get(bpy.utils.flip_name(pb.name)) or ROTATION_MODES[rng.integers(len(ROTATION_MODES))]
    action = animate_randomly(bpy, ob, rng, np.arange(1, 30, 4), modes=modes, scale_sigma=0.1,
                              interpolation="BEZIER")
    frames = np.linspace(1, 29, 37)                     # whole frames and sub-frames
    source = blender_pose_matrices(bpy, ob, frames)
    result = run_edit("mirror", ob)
    ours = blender_pose_matrices(bpy, ob, frames)
    want = S @ source[:, partners(ob, result)] @ S
    assert np.abs(ours[..., :3, 3] - want[..., :3, 3]).max() <= 1e-5 * size_of(want)
    assert np.abs(ours[..., :3, :3] - want[..., :3, :3]).max() <= 1e-5
    new = compat.channels_for(ob, result.action).fcurves
    old = compat.channels_for(ob, action).fcurves
    arm_r = [fc for fc in new if fc.data_path.startswith('pose.bones["Arm.R"]')]
    assert arm_r and all(len(fc.keyframe_points) == 8 and fc.keyframe_points[1].interpolation == "BEZIER"
                         for fc in arm_r)
    assert len(new) == len(old)


def test_unkeyed_channels_holding_values_are_mirrored_too(bpy):
    """Channels without curves play the pose bones' own values: where the two sides' differ, the mirror
    keys them (as Paste X-Flipped swaps them), so the result still plays the partner reflected."""
    ob = rig(bpy)
    frames = np.arange(1, 6)
    rng = np.random.default_rng(13)
    animate_randomly(bpy, ob, rng, frames, modes={pb.name: "XYZ" for pb in ob.pose.bones}, scale_sigma=0.0,
                     with_location=False)
    ob.pose.bones["Hand.L"].location = (0.05, -0.02, 0.03)      # held, not keyed
    ob.pose.bones["Hand.R"].scale = (1.2, 1.2, 1.2)
    source = blender_pose_matrices(bpy, ob, frames)
    result = run_edit("mirror", ob)
    ours = blender_pose_matrices(bpy, ob, frames)
    want = S @ source[:, partners(ob, result)] @ S
    assert np.abs(ours[..., :3, 3] - want[..., :3, 3]).max() <= 1e-5 * size_of(want)
    assert np.abs(ours[..., :3, :3] - want[..., :3, :3]).max() <= 1e-5
