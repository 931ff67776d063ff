"""The mirror command's bad input: a map naming missing bones, a malformed map, a bone paired twice, an
axis not x|y|z, a rig without pairs: exit 2, one ``error:`` line, nothing written, inputs unchanged
(run in one bpy process by ``tests/cli/test_bad_input.py``'s runner). And one good run's JSON."""
import json
import shutil

import pytest

from tests.cli.test_bad_input import REPO, SMALL_BVH, digest, run_batch
from tests.conftest import _bpy

pytestmark = [pytest.mark.skipif(_bpy is None, reason="the CLI needs the bpy module (run scripts/setup.sh)"),
              pytest.mark.bpy_module]

SAMPLE = REPO / "sample_blends" / "humanoid_walk_wave.blend"


def _inputs(tmp_path):
    d = tmp_path / "in"
    (d / "out").mkdir(parents=True)
    shutil.copy(SAMPLE, d / "humanoid.blend")
    (d / "small.bvh").write_text(SMALL_BVH)
    return d


def test_bad_mirror_input_is_one_error_line_and_writes_nothing(tmp_path):
    d = _inputs(tmp_path)
    hum, out = d / "humanoid.blend", d / "out" / "o.blend"
    m = ["mirror", str(hum)]
    raw = [([*m, "--map", "Foo:RightArm"], "--map: no bone named 'Foo'"),
           ([*m, "--map", "LeftArm:Tail,Hips:Nope"], "--map: no bone named 'Tail'"),
           ([*m, "--map", "LeftArm"], "--map expects auto or LEFT:RIGHT pairs separated by commas, got 'LeftArm'"),
           ([*m, "--map", ":RightArm"], "--map expects auto or LEFT:RIGHT pairs"),
           ([*m, "--map", "LeftArm:RightArm,,"], "--map expects auto or LEFT:RIGHT pairs separated by commas, got ''"),
           ([*m, "--map", "LeftArm:RightArm,LeftArm:Hips"], "--map: 'LeftArm' is paired twice"),
           ([*m, "--axis", "w"], "invalid choice: 'w'"),
           ([*m, "--axis", "X"], "invalid choice: 'X'"),
           ([*m, "--action", "Nope"], "no action named 'Nope'"),
           (["mirror", str(d / "small.bvh")], "no left/right bone pairs in 'small'"),
           ([*m, "-o", str(hum)], "-o is the input file: pass --in-place")]
    inputs = sorted(str(x) for x in d.iterdir() if x.is_file())
    cases = [{"id": i, "argv": argv + (["-o", str(out)] if "-o" not in argv else []), "message": message,
              "inputs": inputs, "outputs": [str(out)], "tmp": str(tmp_path)} for i, (argv, message) in enumerate(raw)]
    before = {p: digest(p) for p in inputs}
    results = run_batch(cases, workers=1)
    failures = []
    for case in cases:
        r = results[case["id"]]
        errors = [ln for ln in r["stderr"].splitlines() if ln.startswith("error: ")]
        if r["rc"] != 2 or len(errors) != 1 or case["message"] not in errors[0] or r["changed"] or r["listing_changed"]:
            failures.append(f"{case['argv'][1:]}: exit {r['rc']}, {errors}, changed {r['changed']}")
    assert not failures, "\n".join(failures)
    assert {p: digest(p) for p in before} == before
    assert list((d / "out").iterdir()) == []


def test_mirror_json(tmp_path):
    """A good run: the pairs of the sample humanoid, its centre bones, no warnings, the mirror's own error ~0."""
    from addon.cli import commands
    from addon.cli.parser import parse_args
    d = _inputs(tmp_path)
    data = commands.run(parse_args(["mirror", str(d / "humanoid.blend"), "--map", "auto",
                                    "-o", str(d / "out" / "o.blend")])).data
    assert ["LeftUpLeg", "RightUpLeg"] in data["pairs"] and len(data["pairs"]) == 8
    assert data["centre"] == ["Hips", "Spine", "Spine1", "Neck", "Head"]
    assert data["unpaired"] == [] and data["asymmetric"] == {} and data["warnings"] == []
    assert data["quality"]["mirror_error"]["position_max"] < 1e-5 * data["quality"]["mirror_error"]["size"]
    assert data["options"] == {"action": "", "bone_map": "auto", "axis": "x"}
    json.dumps(data)
