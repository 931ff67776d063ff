"""``motion loop`` on the command line: bad input is one ``error:`` line, exit 2, nothing written and the
input unchanged; a good run writes the loop and its ``--json`` keys."""
import json

import pytest

from tests.bvh_takes import walk_bvh
from tests.cli.test_bad_input import digest, run_batch
from tests.cli.test_commands import motion
from tests.conftest import _bpy

pytestmark = [pytest.mark.skipif(_bpy is None, reason="the CLI needs the bpy module (run scripts/setup.sh)"),
              pytest.mark.bpy_module, pytest.mark.slow]


def test_bad_input_is_one_error_line_and_writes_nothing(tmp_path):
    walk = walk_bvh(tmp_path / "walk.bvh", fps=30.0, frames=90)      # frames 1..90 once imported
    out = tmp_path / "out" / "o.blend"
    out.parent.mkdir()
    table = [(["--range", "100:140"], "the range 100:140 is outside walk's frames 1..90"),
             (["--range", "-20:10"], "the range -20:10 is outside walk's frames 1..90"),
             (["--range", "10:11"], "the range 10:11 is shorter than 2 frames"),
             (["--range", "20:10"], "--range 20:10: the end is before the start"),
             (["--range", "ten"], "--range expects A:B (two frame numbers), got 'ten'"),
             (["--blend", "-3"], "Blend must be"),
             (["--blend", "nan"], "Blend must be a finite number"),
             (["--root", "sideways"], "invalid choice: 'sideways'"),
             (["--cyclic", "--no-cyclic"], "not allowed with argument")]
    cases = [{"id": i, "argv": ["loop", str(walk), *opts, "-o", str(out)], "inputs": [str(walk)],
              "outputs": [str(out)], "tmp": str(tmp_path)} for i, (opts, _m) in enumerate(table)]
    before = digest(walk)
    results = run_batch(cases, workers=1)
    failures = []
    for case, (opts, message) in zip(cases, table):
        r = results[case["id"]]
        errors = [ln for ln in r["stderr"].splitlines() if ln.startswith("error: ")]
        if r["rc"] != 2 or len(errors) != 1 or message not in errors[0] or r["changed"] or r["listing_changed"]:
            failures.append(f"{opts}: exit {r['rc']}, {errors}, changed {r['changed'] + r['listing_changed']}")
    assert not failures, "\n".join(failures)
    assert digest(walk) == before and list(out.parent.iterdir()) == []


def test_loop_json(tmp_path):
    walk = walk_bvh(tmp_path / "walk.bvh", fps=30.0, frames=90, steps=1.0)
    out = tmp_path / "o.blend"
    proc = motion("loop", walk, "--json", "-o", out)
    d = json.loads(proc.stdout)
    assert out.is_file()
    assert d["command"] == "loop" and d["range_found"] and d["cyclic"] == "cycles_modifiers+cyclic_range"
    first, last = d["range"]
    assert last - first >= 15                   # 0.5 s at 30 fps
    assert d["repair"] in ("spread", "inertialize") and d["root"] == "travel"
    assert {"largest_offset_m", "offsets_m", "cycle_offset_m", "seam_cost", "quality"} <= d.keys()
    assert d["options"]["frame_range"] is None
    given = motion("loop", walk, "--range", f"{first:g}:{last:g}", "--root", "inplace", "--no-cyclic", "--json",
                   "-o", out)
    g = json.loads(given.stdout)
    assert g["range"] == [first, last] and not g["range_found"] and g["cyclic"] == "none"
    assert g["cycle_offset_m"] == [0.0, 0.0, 0.0]
