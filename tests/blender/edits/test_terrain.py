"""Terrain on the CMU walk over generated ground meshes (stairs and a slope, built with from_pydata along the
walk's way), checked with Blender's own evaluation (frame_set + pose bones) against the ground's own heights
(computed here from the steps' numbers, not by ray casts): flat ground at the recorded floor changes nothing,
stance feet on the surface within 1 mm, legs never straighter than the source's own, no pop."""
import numpy as np
import pytest

from tests.builders import blender_pose_matrices, curves_by_path, run_edit

RISE, DEPTH, STEPS, GRADE = 0.08, 0.45, 4, 0.12


def world_heads(bpy, ob, frames):
    pose = blender_pose_matrices(bpy, ob, frames)
    mw = np.array(ob.matrix_world)
    return pose[..., :3, 3] @ mw[:3, :3].T + mw[:3, 3]


class Ground:
    """Ground along the walk's way ``d`` (unit, XY) from ``origin``: flat at ``floor`` before ``start`` (metres
    along d), then stairs or a slope; ``height`` is its surface's height at points (..., 3)."""

    def __init__(self, kind, origin, d, floor, start=0.6):
        self.kind, self.origin, self.d, self.floor, self.start = kind, origin, d, floor, start

    def along(self, p):
        return (np.asarray(p)[..., :2] - self.origin[:2]) @ self.d[:2]

    def height(self, p):
        s = self.along(p) - self.start
        if self.kind == "stairs":
            return self.floor + RISE * np.clip(np.floor(s / DEPTH) + 1, 0, STEPS)
        if self.kind == "slope":
            return self.floor + GRADE * np.clip(s, 0, None)
        return np.full(np.shape(s), self.floor)

    def mesh(self, bpy, name="Ground"):
        """Top faces only (quads 6 m wide), as a ray from above sees them."""
        n = np.array([-self.d[1], self.d[0], 0.0])
        edges = [(-3.0, self.start)]
        if self.kind == "stairs":
            edges += [(self.start + i * DEPTH, self.start + (i + 1) * DEPTH) for i in range(STEPS - 1)]
            edges += [(self.start + (STEPS - 1) * DEPTH, 12.0)]
        else:
            edges += [(self.start, 12.0)]
        verts, faces = [], []
        for a, b in edges:
            z0, z1 = (self.height(self.origin + s * self.d) for s in (a + 1e-6, b - 1e-6))
            if self.kind == "stairs":
                z1 = z0
            quad = [self.origin + a * self.d - 3 * n, self.origin + b * self.d - 3 * n,
                    self.origin + b * self.d + 3 * n, self.origin + a * self.d + 3 * n]
            for q, z in zip(quad, (z0, z1, z1, z0)):
                verts.append((float(q[0]), float(q[1]), float(z)))
            faces.append(tuple(range(len(verts) - 4, len(verts))))
        me = bpy.data.meshes.new(name)
        me.from_pydata(verts, [], faces)
        ob = bpy.data.objects.new(name, me)
        bpy.context.scene.collection.objects.link(ob)
        return ob


# Per skeleton: (toe, hip, knee, ankle) bones of each side.
LEGS = {"mb": [("LeftToeBase", "LeftUpLeg", "LeftLeg", "LeftFoot"), ("RightToeBase", "RightUpLeg", "RightLeg",
                                                                         "RightFoot")],
        "max": [("LeftToe", "LeftHip", "LeftKnee", "LeftAnkle"), ("RightToe", "RightHip", "RightKnee", "RightAnkle")]}


def legs_of(walk):
    return LEGS["max" if "LeftKnee" in walk.data.bones else "mb"]


@pytest.fixture(params=["cmu_12_01_walk", "02_01", "131_01", "cmu_12_01_walk moved"])
def walk_on(request, bpy, mocap_dir):
    return _walk_on(bpy, mocap_dir, request.param)


@pytest.fixture
def first_walk(bpy, mocap_dir):
    return _walk_on(bpy, mocap_dir, "cmu_12_01_walk")


def _walk_on(bpy, mocap_dir, param):
    """(walk, source world heads (F, J, 3), frames, its floor as the edit records it, the walk's way): the two
    CMU walks at metre scale (131_01: start, walk, stop, on a 3ds Max-named skeleton), and the first on an object moved up 0.3 m, turned 60 deg about Z and scaled 2x
    (world and armature space then differ by all three)."""
    from mathutils import Matrix

    from addon.blender.files import import_bvh
    from tests.conftest import CMU_METRES
    name, _, moved = param.partition(" ")
    walk = import_bvh(mocap_dir / f"{name}.bvh", scale=CMU_METRES)
    if moved:
        walk.matrix_world = Matrix.Translation((0, 0, 0.3)) @ Matrix.Rotation(np.pi / 3, 4, "Z") @ Matrix.Scale(2, 4)
        bpy.context.view_layer.update()
    frames = np.arange(1, int(walk.animation_data.action.frame_range[1]) + 1)
    heads = world_heads(bpy, walk, frames)
    names = [b.name for b in walk.data.bones]
    hips = heads[:, names.index("Hips")]
    d = hips[-1] - hips[0]
    d[2] = 0
    d /= np.linalg.norm(d)
    plane = Ground("flat", hips[0], d, 0.0).mesh(bpy, "Probe")
    probe = run_edit("terrain", walk, ground="Probe")
    walk.animation_data.action = bpy.data.actions[probe.sources[0].name]
    bpy.data.objects.remove(plane)
    return walk, heads, frames, probe.details.floor_m, hips[0], d


def test_flat_ground_at_the_recorded_floor_changes_nothing(bpy, walk_on):
    walk, heads, frames, floor, origin, d = walk_on
    Ground("flat", origin, d, floor).mesh(bpy)
    result = run_edit("terrain", walk, ground="Ground")
    assert np.abs(world_heads(bpy, walk, frames) - heads).max() < 1e-6
    assert result.details.unreached_frames == [] and result.details.off_ground_frames == 0


def test_a_walk_leaving_the_mesh_is_warned_of(bpy, first_walk):
    """A 1 m square of flat ground under the walk's start: the walk (about 3.5 m long) leaves it, and the
    warning gives the frames where a foot is over no ground (the recorded floor is kept there)."""
    walk, heads, frames, floor, origin, d = first_walk
    me = bpy.data.meshes.new("Patch")
    me.from_pydata([(origin[0] + x, origin[1] + y, floor) for x, y in ((-.5, -.5), (.5, -.5), (.5, .5), (-.5, .5))],
                   [], [(0, 1, 2, 3)])
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Patch", me))
    result = run_edit("terrain", walk, ground="Patch")
    off = result.details.off_ground_frames
    assert 0 < off < len(frames)
    assert [w for w in result.warnings if w.startswith(f"a foot is over no part of 'Patch' on {off} frames")]
    assert np.abs(world_heads(bpy, walk, frames) - heads).max() < 1e-6      # flat where it is: nothing moved


@pytest.mark.parametrize("kind", ["stairs", "slope"])
def test_the_walk_climbs_with_its_feet_on_the_ground(bpy, walk_on, kind):
    walk, heads, frames, floor, origin, d = walk_on
    source = walk.animation_data.action
    before = curves_by_path(walk, source)
    ground = Ground(kind, origin, d, floor)
    ground.mesh(bpy)
    result = run_edit("terrain", walk, ground="Ground")
    det = result.details
    new = world_heads(bpy, walk, frames)
    names = [b.name for b in walk.data.bones]
    legs = legs_of(walk)
    assert det.feet == [leg[0] for leg in legs]
    climbed = ground.height(heads[-1, names.index("Hips")]) - floor
    assert climbed > 0.2 and det.pelvis_m[1] > 0.5 * climbed
    unreached = set(det.unreached_frames)
    assert len(unreached) < 0.05 * len(frames)
    checked = 0
    for foot, spans in det.contacts.items():
        j = names.index(foot)
        for a, b in spans:
            on = [int(f) - 1 for f in range(int(a), int(b) + 1) if f not in unreached]
            above = new[on, j, 2] - ground.height(new[on, j])       # over the surface under the toe now
            assert np.abs(above - (heads[on, j, 2] - floor)).max() < 1e-3, (foot, a, b)
            checked += len(on)
    assert checked > 100
    for _toe, hip, _knee, ankle in legs:
        a, h = names.index(ankle), names.index(hip)
        ext = [np.linalg.norm(p[:, a] - p[:, h], axis=-1).max() for p in (heads, new)]
        assert ext[1] <= ext[0] + 1e-5
    step = lambda p: np.linalg.norm(np.diff(p, axis=0), axis=-1).max()     # noqa: E731
    assert step(new) <= 1.5 * step(heads) + 1e-3
    after = curves_by_path(walk, result.action)
    changed = {k[0] for k in before if not np.array_equal(before[k], after.get(k))}
    rekeyed = {f'pose.bones["{b}"].rotation_euler' for leg in legs for b in leg[1:]}
    assert 'pose.bones["Hips"].location' in changed and changed - {'pose.bones["Hips"].location'} <= rekeyed


def test_a_ground_from_another_file(bpy, first_walk, tmp_path):
    walk, heads, frames, floor, origin, d = first_walk
    source = walk.animation_data.action
    ob = Ground("stairs", origin, d, floor).mesh(bpy, "Stairs")
    here = curves_by_path(walk, run_edit("terrain", walk, ground="Stairs").action)
    path = tmp_path / "stairs.blend"
    bpy.data.libraries.write(str(path), {ob})
    bpy.data.objects.remove(ob)
    walk.animation_data.action = source
    result = run_edit("terrain", walk, ground=f"{path}:Stairs")
    there = curves_by_path(walk, result.action)
    assert here.keys() == there.keys() and all(np.array_equal(here[k], there[k]) for k in here)
    assert "Stairs" not in bpy.data.objects and result.details.ground == "Stairs"


def test_the_command_line_and_its_json_keys(bpy, first_walk, tmp_path):
    from addon.cli import commands
    from addon.cli.parser import parse_args
    walk, heads, frames, floor, origin, d = first_walk
    Ground("slope", origin, d, floor).mesh(bpy, "Slope")
    scene_file = tmp_path / "walk.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_file))
    data = commands.run(parse_args(["terrain", str(scene_file), "--ground", "Slope", "-o",
                                    str(tmp_path / "out.blend")])).data
    assert list(data) == ["armature", "action", "source_actions", "frame_start", "frame_end", "fps", "ground", "feet",
                          "floor_m", "contacts", "pelvis_m", "unreached_frames", "low_swing_frames",
                          "off_ground_frames", "quality", "output", "warnings", "command", "options"]
    assert data["floor_m"] == pytest.approx(floor) and data["ground"] == "Slope"
    assert data["options"]["ground"] == "Slope" and (tmp_path / "out.blend").is_file()


def test_a_y_up_scaled_armature_walks_the_stairs_like_the_z_up_one(bpy, first_walk):
    """The walk made Y-up and scaled as a Mixamo download is (the object rotated 90 deg about X at scale
    0.01, the armature's own space Y-up): the same contacts and, in the world, the same climb within the
    issue's 1 mm (measured 0.11 mm: the Y-up keys are float32 at 100x the numbers, and near-straight knees
    turn that rounding into tenths of a millimetre)."""
    from addon.blender import compat
    from tests.builders import make_y_up
    walk, heads, frames, floor, origin, d = first_walk
    Ground("stairs", origin, d, floor).mesh(bpy)
    z_up = run_edit("terrain", walk, ground="Ground")
    z_heads = world_heads(bpy, walk, frames)
    compat.assign_action(walk, bpy.data.actions[z_up.sources[0].name])
    make_y_up(bpy, walk)
    assert abs(walk.matrix_world.to_scale()[0] - 0.01) < 1e-9
    y_up = run_edit("terrain", walk, ground="Ground")
    assert y_up.details.contacts == z_up.details.contacts
    assert abs(y_up.details.floor_m - z_up.details.floor_m) < 1e-6
    assert np.abs(world_heads(bpy, walk, frames) - z_heads).max() < 1e-3
