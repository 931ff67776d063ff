"""The benchmark (bench/bench_edits.py) runs end to end at its 10-second size.

Only that it completes and writes the JSON it documents: no timing is asserted (the
numbers depend on the machine). Blender's slow baselines are skipped; the I/O floors run.
"""
import json
import os
import subprocess
import sys

import pytest

from tests.conftest import REPO, _bpy

pytestmark = [pytest.mark.skipif(_bpy is None, reason="the benchmark needs the bpy module (run scripts/setup.sh)"),
              pytest.mark.bpy_module, pytest.mark.slow, pytest.mark.bench]

OPS = ("resample", "freeze_local", "freeze_world", "splice",
       "resample_quat", "freeze_local_quat", "freeze_world_quat", "splice_quat")
FLOORS = ("io_floor_resample", "io_floor_freeze_local", "io_floor_freeze_world", "io_floor_splice")


def test_bench_runs_at_ten_seconds(tmp_path):
    out = tmp_path / "bench.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, str(REPO / "bench" / "bench_edits.py"), "--sizes", "10s",
                           "--skip-baselines-over", "0", "--repeat", "1", "--no-profile", "--json", str(out)],
                          capture_output=True, text=True, env=env, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "resample 120->30 fps" in proc.stdout and "Targets" in proc.stdout
    data = json.loads(out.read_text())
    assert {"machine", "args", "definitions", "sizes", "targets", "text"} <= data.keys()
    assert {"cpu", "cores", "ram_gb", "bpy", "date"} <= data["machine"].keys()
    take = data["sizes"]["10s"]
    info = take["info"]
    assert info["frames"] == 1200 and not info["baselines_run"]
    assert info["walk"]["curves"] * 1200 == info["walk"]["keys"]
    for name in OPS:
        row = take["ops"][name]
        assert {"wall_s", "read_s", "core_s", "write_s", "py_peak_mb", "rss_peak_mb", "key_data_mb"} <= row.keys()
    for suffix in ("", "_quat"):
        for name in FLOORS:
            assert {"wall_s", "read_s", "write_s", "keys_read", "keys_written"} <= take["baselines"][name + suffix].keys()
    assert {"fk_core", "fk_new_output", "first_touch", "action_copy"} <= take["baselines"].keys()
    assert not {"bake_resample", "bake_freeze", "bake_splice", "fk_python_loop"} & take["baselines"].keys()
    assert {"resample_vs_floor", "fk_rate", "memory_resample"} <= data["targets"].keys()


def test_loop_bench_runs_at_ten_seconds(tmp_path):
    """bench/bench_loop.py at 10 s without the NLA bake: the edit, the given range and the I/O floor."""
    out = tmp_path / "loop.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, str(REPO / "bench" / "bench_loop.py"), "--sizes", "10s", "--repeat", "1",
                           "--skip-baselines-over", "0", "--json", str(out)],
                          capture_output=True, text=True, env=env, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "the key I/O floor" in proc.stdout
    row = json.loads(out.read_text())["sizes"]["10s"]
    assert row["frames"] == 1200 and row["keys_read"] == row["curves"] * 1200 and "blender_s" not in row
    assert row["range"][1] - row["range"][0] >= 60           # 0.5 s at 120 fps
    assert {"auto_s", "given_s", "floor_s", "auto_vs_floor", "given_vs_floor"} <= row.keys()


def test_blend_bench_runs_at_ten_seconds(tmp_path):
    """bench/bench_blend.py (run on its own, not by run.sh) at 10 s without the NLA bake: the time warp,
    the core blend and the edit on Blender data, with the keys its README section and RESULTS.md quote."""
    out = tmp_path / "blend.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, str(REPO / "bench" / "bench_blend.py"), "--sizes", "10s",
                           "--skip-baselines-over", "0", "--repeat", "1", "--json", str(out)],
                          capture_output=True, text=True, env=env, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(out.read_text())
    assert {"machine", "rows", "targets", "judged"} <= data.keys()
    row = data["rows"]["10s"]
    assert row["frames_a"] == 1200 and abs(row["frames_b"] - 1.25 * 1200) <= 2     # the walk and its 0.8 retime
    assert {"warp_s", "grid", "full_grid_cells", "slope_range", "map_error_frames", "core_s", "edit_s",
            "edit_read_s", "edit_core_s", "edit_write_s", "quality"} <= row.keys()
    assert "nla_s" not in row
    assert 1.0 < row["slope_range"][0] <= row["slope_range"][1] < 1.6   # B advances about 1.25 frames per frame of A


def test_footlock_bench_runs_on_a_short_take(tmp_path):
    """bench/bench_footlock.py end to end on a 2-second take (its bake on the first second, scaled)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, str(REPO / "bench" / "bench_footlock.py"), "--seconds", "2",
                           "--slice", "1", "--repeat", "1"], capture_output=True, text=True, env=env, cwd=REPO,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "footlock edit:" in proc.stdout and "scaled linearly to 240" in proc.stdout
    assert "x faster than Blender" in proc.stdout


def test_mirror_bench_runs_at_ten_seconds(tmp_path):
    """bench/bench_mirror.py at 10 s with a 2-frame paste loop: its rows and targets, no timing asserted."""
    out = tmp_path / "mirror.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, str(REPO / "bench" / "bench_mirror.py"), "--sizes", "10s", "--repeat", "1",
                           "--loop-frames", "2", "--json", str(out)],
                          capture_output=True, text=True, env=env, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(out.read_text())
    rows = data["rows"]["10s"]
    assert set(rows) == {"euler", "quaternion", "euler_symmetric_rest"}
    for row in rows.values():
        assert {"edit_s", "floor_s", "loop_s", "vs_loop", "vs_floor", "pairs"} <= row.keys()
        assert row["loop_extrapolated"] and row["loop_frames_measured"] == 2 and row["pairs"] == 12
    assert len(data["judged"]) == 6
