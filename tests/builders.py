"""Armatures and actions built in tests through Blender's own API (independent of the add-on)."""
import math

import numpy as np

ROTATION_MODES = ("QUATERNION", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "AXIS_ANGLE")
INHERIT_SCALE = ("FULL", "FIX_SHEAR", "ALIGNED", "AVERAGE", "NONE", "NONE_LEGACY")


def edit_armature(bpy, name, bones, object_matrix=None):
    """Create an armature object from [(name, parent, head, tail, roll, connected), ...]."""
    arm = bpy.data.armatures.new(name)
    ob = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    if object_matrix is not None:
        ob.matrix_world = object_matrix
    with bpy.context.temp_override(active_object=ob, object=ob, selected_objects=[ob],
                                   selected_editable_objects=[ob]):
        bpy.ops.object.mode_set(mode="EDIT")
        for bname, parent, head, tail, roll, connected in bones:
            eb = arm.edit_bones.new(bname)
            eb.head, eb.tail, eb.roll = head, tail, roll
            if parent:
                eb.parent = arm.edit_bones[parent]
                eb.use_connect = connected
        bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.view_layer.update()  # builds ob.pose (avoids a 4.5/5.0 crash on unbuilt poses)
    return ob


def random_tree(bpy, n_bones, rng, name="Rig", connected_share=0.5, object_matrix=None):
    bones = [("b0", None, (0, 0, 0), (0, 0.2, 1.0), rng.uniform(-3, 3), False)]
    tails = {"b0": np.array([0, 0.2, 1.0])}
    for i in range(1, n_bones):
        parent = f"b{rng.integers(0, i)}"
        connected = rng.random() < connected_share
        head = tails[parent] if connected else tails[parent] + rng.normal(scale=0.3, size=3)
        tail = head + rng.normal(size=3) * 0.5 + np.array([0, 0, 0.3])
        bones.append((f"b{i}", parent, tuple(head), tuple(tail), rng.uniform(-3, 3), connected))
        tails[f"b{i}"] = tail
    return edit_armature(bpy, name, bones, object_matrix)


def humanoid_bones():
    """A small humanoid: (name, parent, head, tail, roll, connected), Z up, facing -Y."""
    return [
        ("Hips", None, (0, 0, 1.0), (0, 0, 1.1), 0, False),
        ("Spine", "Hips", (0, 0, 1.1), (0, 0, 1.3), 0, True),
        ("Spine1", "Spine", (0, 0, 1.3), (0, 0, 1.45), 0, True),
        ("Neck", "Spine1", (0, 0, 1.45), (0, 0, 1.55), 0, True),
        ("Head", "Neck", (0, 0, 1.55), (0, 0, 1.75), 0, True),
        ("LeftArm", "Spine1", (0.18, 0, 1.42), (0.45, 0, 1.42), 0.3, False),
        ("LeftForeArm", "LeftArm", (0.45, 0, 1.42), (0.7, 0, 1.42), 0, True),
        ("LeftHand", "LeftForeArm", (0.7, 0, 1.42), (0.8, 0, 1.42), 0, True),
        ("RightArm", "Spine1", (-0.18, 0, 1.42), (-0.45, 0, 1.42), -0.3, False),
        ("RightForeArm", "RightArm", (-0.45, 0, 1.42), (-0.7, 0, 1.42), 0, True),
        ("RightHand", "RightForeArm", (-0.7, 0, 1.42), (-0.8, 0, 1.42), 0, True),
        ("LeftUpLeg", "Hips", (0.1, 0, 0.95), (0.1, 0, 0.5), 0, False),
        ("LeftLeg", "LeftUpLeg", (0.1, 0, 0.5), (0.1, 0, 0.08), 0, True),
        ("LeftFoot", "LeftLeg", (0.1, 0, 0.08), (0.1, -0.15, 0.0), 0, True),
        ("RightUpLeg", "Hips", (-0.1, 0, 0.95), (-0.1, 0, 0.5), 0, False),
        ("RightLeg", "RightUpLeg", (-0.1, 0, 0.5), (-0.1, 0, 0.08), 0, True),
        ("RightFoot", "RightLeg", (-0.1, 0, 0.08), (-0.1, -0.15, 0.0), 0, True),
    ]


def rotation_values(mode, rng, n):
    if mode == "QUATERNION":
        return rng.normal(size=(n, 4)) * rng.uniform(0.5, 2.0, size=(n, 1))  # not unit on purpose
    if mode == "AXIS_ANGLE":
        return np.concatenate([rng.uniform(-3, 3, size=(n, 1)), rng.normal(size=(n, 3))], axis=1)
    return rng.uniform(-math.pi, math.pi, size=(n, 3))


def key_curve(bpy, action_or_bag, ob, data_path, index, group, frames, values, interpolation="LINEAR"):
    """Keys through the plain per-key API (independent of the add-on's writer)."""
    from addon.blender import compat
    fc = compat.new_fcurve(action_or_bag, data_path, index, group)
    for f, v in zip(frames, values):
        kp = fc.keyframe_points.insert(float(f), float(v), options={"FAST"})
        kp.interpolation = interpolation
    fc.update()
    return fc


def animate_randomly(bpy, ob, rng, frames, modes=None, scale_sigma=0.3, interpolation="LINEAR",
                     action_name="Random", with_location=True):
    """Give every bone random keys in a random rotation mode; returns the action."""
    from addon.blender import compat
    modes = modes or {}
    action, bag = compat.new_action_for(ob, action_name)
    n = len(frames)
    for pb in ob.pose.bones:
        pb.rotation_mode = modes.get(pb.name, ROTATION_MODES[rng.integers(len(ROTATION_MODES))])
        prop = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(
            pb.rotation_mode, "rotation_euler")
        vals = rotation_values(pb.rotation_mode, rng, n)
        for i in range(vals.shape[1]):
            key_curve(bpy, bag, ob, pb.path_from_id(prop), i, pb.name, frames, vals[:, i], interpolation)
        if scale_sigma:
            s = np.exp(rng.normal(scale=scale_sigma, size=(n, 3)))
            for i in range(3):
                key_curve(bpy, bag, ob, pb.path_from_id("scale"), i, pb.name, frames, s[:, i], interpolation)
        if with_location:
            loc = rng.normal(scale=0.2, size=(n, 3))
            for i in range(3):
                key_curve(bpy, bag, ob, pb.path_from_id("location"), i, pb.name, frames, loc[:, i], interpolation)
    return action


def blender_pose_matrices(bpy, ob, frames):
    """(F, J, 4, 4) pose_bone.matrix after scene.frame_set, bones in armature order."""
    scene = bpy.context.scene
    out = np.empty((len(frames), len(ob.pose.bones), 4, 4))
    for i, f in enumerate(frames):
        fi = int(np.floor(f))
        scene.frame_set(fi, subframe=float(f - fi))
        for j, pb in enumerate(ob.pose.bones):
            out[i, j] = np.array(pb.matrix)
    return out


def blender_basis_matrices(bpy, ob, frames):
    """(F, J, 4, 4) pose_bone.matrix_basis of every bone as Blender plays each (sub-)frame."""
    scene = bpy.context.scene
    out = np.empty((len(frames), len(ob.pose.bones), 4, 4))
    for i, f in enumerate(frames):
        whole = int(np.floor(f + 1e-9))
        scene.frame_set(whole, subframe=float(f - whole))
        out[i] = [np.array(pb.matrix_basis) for pb in ob.pose.bones]
    return out


def core_order(ob, skeleton):
    """Index array mapping skeleton joint ids to ob.pose.bones order."""
    names = [pb.name for pb in ob.pose.bones]
    return np.array([names.index(n) for n in skeleton.names])


def world_heads_and_rotations(bpy, ob, frames):
    """Bone heads in world space (F, J, 3) and rotations from rest W = R(pose) R(rest)^-1 (F, J, 3, 3)."""
    pose = blender_pose_matrices(bpy, ob, frames)
    mw = np.array(ob.matrix_world)
    heads = pose[..., :3, 3] @ mw[:3, :3].T + mw[:3, 3]
    rest = np.array([np.array(b.matrix_local)[:3, :3] for b in ob.data.bones])
    w = pose[..., :3, :3] @ np.swapaxes(rest, -1, -2)
    return heads, w


def rotation_angle(a, b):
    """Angles (radians) between rotation matrices."""
    r = np.swapaxes(a, -1, -2) @ b
    skew = np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1)
    return np.arctan2(np.linalg.norm(skew, axis=-1) / 2, (np.trace(r, axis1=-2, axis2=-1) - 1) / 2)


def polar(m):
    """The rotation nearest to each (..., 3, 3) matrix (U V^T of its SVD): a bone's orientation in a pose
    matrix that carries scale, or a rest matrix a little off orthonormal."""
    u, _, vt = np.linalg.svd(np.asarray(m, np.float64))
    return u @ vt


def blender_orientations(bpy, ob, bones, frames):
    """{bone: (F, 3, 3)} the polar rotation of pose_bone.matrix as Blender plays each (sub-)frame."""
    scene = bpy.context.scene
    out = {b: np.empty((len(frames), 3, 3)) for b in bones}
    for i, f in enumerate(frames):
        whole = int(np.floor(f + 1e-9))
        scene.frame_set(whole, subframe=float(f - whole))
        for b in bones:
            out[b][i] = polar(np.array(ob.pose.bones[b].matrix)[:3, :3])
    return out


def curves_by_path(ob, action):
    from addon.blender import compat
    from addon.blender.read import read_keys
    return {(fc.data_path, fc.array_index): read_keys(fc) for fc in compat.channels_for(ob, action).fcurves}


def run_edit(name, ob, **options):
    """Run edit ``name`` of the registry on ``ob`` with these options (the operators' and CLI's path)."""
    from addon.blender.edits import edit_named
    edit = edit_named(name)
    return edit(ob, edit.options(**options))


def make_y_up(bpy, ob):
    """Rotate the armature data -90 deg about X and scale it 100x, then give the object the inverse
    (90 deg about X, scale 0.01): the world pose is unchanged, armature space is Y-up."""
    from mathutils import Matrix
    fix = Matrix.Rotation(-math.pi / 2, 4, "X") @ Matrix.Scale(100.0, 4)
    ob.data.transform(fix)
    ob.matrix_world = ob.matrix_world @ fix.inverted()
    scale_root_keys(ob, 100.0)     # pose-bone locations are in (unscaled) bone axes: 100x the units
    bpy.context.view_layer.update()


def scale_root_keys(ob, factor):
    from addon.blender import compat
    for fc in compat.channels_for(ob, ob.animation_data.action).fcurves:
        if fc.data_path.endswith(".location"):
            for kp in fc.keyframe_points:
                kp.co[1] *= factor
            fc.update()
