"""Bad input to the IK edits (reach, terrain) on the command line: one ``error:`` line naming the problem,
exit 2, nothing written, the input byte-identical (the cases run as ``test_bad_input``'s table does)."""
import shutil

import pytest

from tests.cli.test_bad_input import digest, run_batch
from tests.conftest import REPO, _bpy

pytestmark = [pytest.mark.skipif(_bpy is None, reason="the CLI needs the bpy module (run scripts/setup.sh)"),
              pytest.mark.bpy_module]

SAMPLE = REPO / "sample_blends" / "humanoid_walk_wave.blend"


def cases(hum, out, plane):
    reach = ["reach", hum, "--target", "0.5,-0.3,1.2"]
    return [
        (["reach", hum, "--bone", "Nope", "--target", "0,0,1", "-o", out], "no bone named 'Nope'"),
        (["reach", hum, "--bone", "LeftHand", "--target", "Nope", "-o", out], "no object named 'Nope' to reach"),
        (["reach", hum, "--bone", "LeftHand", "--target", "nan,0,1", "-o", out], "three finite numbers"),
        (["reach", hum, "--bone", "LeftHand", "--target", "1,2", "-o", out], "three finite numbers"),
        (["reach", hum, "--bone", "LeftHand", "--target", "", "-o", out], "--target needs an object's name"),
        ([*reach, "--bone", "LeftHand", "--range", "5000:6000", "-o", out], "outside the motion's frames"),
        ([*reach, "--bone", "LeftHand", "--range", "20:10", "-o", out], "the end is before the start"),
        ([*reach, "--bone", "LeftHand", "--blend", "-1", "-o", out], "at least 0"),
        ([*reach, "--bone", "Hips", "-o", out], "has no two bones above it"),
        ([*reach, "--bone", "LeftHand", "--hold", "grab", "-o", out], "invalid choice"),
        ([*reach, "-o", out], "required: --bone"),
        (["terrain", hum, "--ground", "Humanoid", "-o", out], "the ground 'Humanoid' is not a mesh (it is an armature)"),
        (["terrain", hum, "--ground", "Nope", "-o", out], "no object named 'Nope' to walk on"),
        (["terrain", hum, "--ground", "", "-o", out], "--ground needs a mesh object's name"),
        (["terrain", hum, "--ground", hum.parent / "missing.blend", "-o", out], "ground file not found"),
        (["terrain", hum, "--ground", f"{hum}:Nope", "-o", out], "has no object named 'Nope'"),
        (["terrain", hum, "--ground", hum, "-o", out], "holds 0 mesh objects: name one"),
        (["terrain", hum, "--ground", f"{hum}:Humanoid", "-o", out], "is not a mesh (it is an armature)"),
        (["terrain", hum, "--ground", plane, "--feet", "Nope", "-o", out], "no bone named 'Nope' (--feet)"),
        (["terrain", hum, "-o", out], "required: --ground"),
    ]


def plane_file(bpy, path):
    """A .blend holding one mesh object (a 20 m plane at z = 0), written with Blender's own API."""
    me = bpy.data.meshes.new("Plane")
    me.from_pydata([(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)], [], [(0, 1, 2, 3)])
    ob = bpy.data.objects.new("Plane", me)
    bpy.data.libraries.write(str(path), {ob})
    return path


def test_bad_input_to_the_ik_edits(bpy, tmp_path):
    if not SAMPLE.is_file():
        pytest.skip("sample_blends/humanoid_walk_wave.blend is missing (scripts/make_samples.py)")
    hum = tmp_path / "humanoid.blend"
    shutil.copy(SAMPLE, hum)
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "o.blend"
    plane = plane_file(bpy, tmp_path / "plane.blend")
    table = [{"id": i, "argv": list(map(str, argv)), "message": message, "inputs": [str(hum)],
              "outputs": [str(out)], "tmp": str(tmp_path)} for i, (argv, message) in enumerate(cases(hum, out, plane))]
    before = digest(hum), digest(plane)
    results = run_batch(table, workers=1)
    failures = []
    for case in table:
        r = results.get(case["id"])
        errors = [ln for ln in r["stderr"].splitlines() if ln.startswith("error: ")] if r else []
        ok = (r is not None and r["rc"] == 2 and len(errors) == 1 and case["message"] in errors[0]
              and "Traceback" not in r["stderr"] and not r["changed"] and not r["listing_changed"])
        if not ok:
            failures.append(f"{case['argv'][:1] + case['argv'][2:]}: {r and r['rc']} {errors or (r and r['stderr'][-600:])}")
    assert failures == []
    assert (digest(hum), digest(plane)) == before
