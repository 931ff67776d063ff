"""``motion batch``: a library of ~20 takes through every command in worker processes, the report and
exit codes, resuming after a killed worker and an interrupted parent, no state leaking between files,
and a Dask cluster on 127.0.0.1 giving the local run's results.

The batch runs in a subprocess as users run it, ``python -m addon.cli batch ...``. "Unreadable" is a dangling symbolic link (the tests run as root,
who reads a chmod 000 file anyway); "corrupt" is a .bvh that is not BVH text and one cut off in its
hierarchy.
"""
import glob
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.blend_file import PROCESS_FIELDS, differing_fields, is_pointer
from tests.conftest import REPO, _bpy, in_ci
from tests.dask_local import local_cluster

# Blender 5.0 writes the same block addresses in every process; 4.x writes memory addresses.
STABLE_ADDRESSES = _bpy is not None and _bpy.app.version >= (5, 0, 0)

pytestmark = [pytest.mark.skipif(_bpy is None, reason="the batch workers need the bpy module (run scripts/setup.sh)"),
              pytest.mark.bpy_module, pytest.mark.slow]

SHARED = {"cmu": ["cmu_12_01_walk", "02_01", "131_01", "cmu-13_26", "14_37", "01_01", "05_20-mb", "05_20-daz"],
          "other": ["reactidle_003_genuine", "fairmotion_sinusoidal"]}
MB = ["cmu/cmu_12_01_walk", "cmu/02_01", "cmu/cmu-13_26", "cmu/01_01", "cmu/05_20-mb"]   # Spine1, LeftArm...
GENERATED = [f"gen/chain_{i}" for i in range(6)] + [f"gen/blend/chain_{i}" for i in (6, 7)]
BROKEN = {"broken/not_bvh.bvh": "not a BVH file", "broken/truncated.bvh": "", "broken/gone.bvh": "cannot read"}


def env():
    return dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def batch_cmd(*args):
    return [sys.executable, "-m", "addon.cli", "batch", *map(str, args)]


def batch(*args, check=None):
    proc = subprocess.run(batch_cmd(*args), capture_output=True, text=True, env=env(), cwd=REPO, timeout=300)
    if check is not None:
        assert proc.returncode == check, proc.stderr[-3000:]
    return proc


def chain_bvh(frames, fps, phase):
    """A 3-joint chain (Hips > Spine1 > LeftArm) with smooth motion, written as BVH text."""
    lines = ["HIERARCHY", "ROOT Hips", "{", "\tOFFSET 0 0 0",
             "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
             "\tJOINT Spine1", "\t{", "\t\tOFFSET 0 10 0", "\t\tCHANNELS 3 Zrotation Xrotation Yrotation",
             "\t\tJOINT LeftArm", "\t\t{", "\t\t\tOFFSET 5 5 0", "\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation",
             "\t\t\tEnd Site", "\t\t\t{", "\t\t\t\tOFFSET 5 0 0", "\t\t\t}", "\t\t}", "\t}", "}",
             "MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / fps:.8f}"]
    t = np.arange(frames) / fps
    for ti in t:
        w = 2 * np.pi * ti + phase
        row = [ti * 20, 30 + np.sin(w), 0, 10 * np.sin(w), 5 * np.cos(w), 0,
               20 * np.sin(w), 0, 10 * np.cos(w), 45 * np.sin(2 * w), 10, 0]
        lines.append(" ".join(f"{v:.5f}" for v in row))
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def library(tmp_path_factory, mocap_dir):
    """21 takes: 10 shared mocap files, 6 generated BVH chains, 2 .blend files made with Blender's BVH
    importer from generated chains, 2 corrupt files and an unreadable one."""
    root = tmp_path_factory.mktemp("batch") / "lib"
    for sub, names in SHARED.items():
        (root / sub).mkdir(parents=True)
        for name in names:
            shutil.copy(mocap_dir / f"{name}.bvh", root / sub / f"{name}.bvh")
    (root / "gen" / "blend").mkdir(parents=True)
    for i in range(6):
        (root / "gen" / f"chain_{i}.bvh").write_text(chain_bvh(40 + 20 * i, (30, 60, 120)[i % 3], i))
    make_blends(root)
    (root / "broken").mkdir()
    (root / "broken" / "not_bvh.bvh").write_text("this is not motion capture\n1 2 3\n")
    (root / "broken" / "truncated.bvh").write_text(chain_bvh(10, 30, 0)[:120])
    os.symlink(root / "broken" / "missing-target.bvh", root / "broken" / "gone.bvh")
    return root


def make_blends(root):
    """Two .blend takes written by Blender (through the add-on's BVH import), in this process."""
    bpy = _bpy
    from addon.blender.files import import_bvh
    for i in (6, 7):
        src = root.parent / f"chain_{i}.bvh"
        src.write_text(chain_bvh(90, 60, i))
        bpy.ops.wm.read_factory_settings(use_empty=True)
        import_bvh(src)
        bpy.ops.wm.save_as_mainfile(filepath=str(root / "gen" / "blend" / f"chain_{i}.blend"), copy=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)


def n_inputs():
    return sum(len(v) for v in SHARED.values()) + len(GENERATED) + len(BROKEN)


def by_rel(report, out_dir):
    return {str(Path(i["output"]).relative_to(out_dir).with_suffix("")): i for i in report["items"]}


def leftovers(out_dir):
    return [p for p in glob.glob(f"{out_dir}/**/.*", recursive=True)]


def check_report(report, out_dir, expect_done, suffix=".blend"):
    items = by_rel(report, out_dir)
    assert len(report["items"]) == report["total"] == n_inputs()
    assert report["counts"] == {s: sum(1 for i in report["items"] if i["status"] == s)
                                for s in ("done", "up-to-date", "failed")}
    for rel in expect_done:
        assert items[rel]["status"] == "done", items[rel]
    for rel, message in BROKEN.items():
        item = items[str(Path(rel).with_suffix(""))]
        assert item["status"] == "failed" and message in item["error"], item
    for item in report["items"]:
        out = Path(item["output"])
        assert out.suffix == suffix
        if item["status"] == "done":
            assert out.is_file() and Path(str(out) + ".motion.json").is_file()
            assert item["error"] is None
        else:
            assert item["error"]
    assert not leftovers(out_dir)
    return items


def test_usage_errors_write_nothing(library, tmp_path):
    out = tmp_path / "out"
    cases = [
        ([library, "--out-dir", out, "--", "resample"], "one of the arguments --fps"),
        ([library, "--out-dir", out, "--", "resample", "--fps", "30", "-o", "x.blend"], "-o is not a batch option"),
        ([library, "--out-dir", out, "--", "info"], "COMMAND must be one of"),
        ([library, "--out-dir", out, "resample", "--fps", "30"], "after '--'"),
        ([library / "nothing*.bvh", "--out-dir", out, "--", "resample", "--fps", "30"], "no file matches"),
        ([library, "--out-dir", out, "--", "splice", "--upper", tmp_path / "nope.bvh"], "file not found"),
        ([library / "cmu" / "02_01.bvh", tmp_path / "02_01.blend", "--out-dir", out, "--", "resample", "--fps", "30"],
         "would both write"),
    ]
    (tmp_path / "02_01.blend").write_bytes(b"x")
    for args, message in cases:
        proc = batch(*args)
        errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
        assert proc.returncode == 2 and len(errors) == 1 and message in errors[0], (args, proc.stderr)
        assert "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.fixture(scope="module")
def resampled(library, tmp_path_factory):
    """The library resampled to 30 fps with 2 workers (folder order)."""
    out = tmp_path_factory.mktemp("resampled")
    report = out.parent / f"{out.name}.json"
    proc = batch(library, "--out-dir", out, "--jobs", 2, "--report", report, "--", "resample", "--fps", 30, check=3)
    return out, json.loads(report.read_text()), proc


def test_resample_library_report_and_rerun(library, resampled, tmp_path):
    first_out, report, proc = resampled
    check_report(report, first_out, MB + GENERATED + ["other/fairmotion_sinusoidal", "cmu/14_37"])
    out = tmp_path / "out"          # reruns on a copy (other tests compare the first run's outputs)
    shutil.copytree(first_out, out)
    items = {rel: dict(i, output=str(out / Path(i["output"]).relative_to(first_out)))
             for rel, i in by_rel(report, first_out).items()}
    assert report["counts"]["failed"] == len(BROKEN)
    progress = [ln for ln in proc.stderr.splitlines() if ln.startswith("[")]
    assert len(progress) == n_inputs() and progress[-1].startswith(f"[{n_inputs()}/{n_inputs()}] ")
    assert any(ln.startswith("[") and "cmu/02_01.bvh: done" in ln and "files/s, ETA" in ln for ln in progress)
    assert "failed: " in proc.stderr.splitlines()[-1]
    sidecar = json.loads(Path(items["cmu/02_01"]["output"] + ".motion.json").read_text())
    assert sidecar["recipe"]["command"] == "resample" and sidecar["recipe"]["options"]["options"]["fps"] == 30
    assert sidecar["recipe"]["version"] == "0.1.0" and len(sidecar["recipe"]["input_sha256"]) == 64
    # a rerun: everything done is up to date, only the broken files run again; --json prints the report
    again = batch(library, "--out-dir", out, "--json", "--", "resample", "--fps", 30, check=3)
    rerun = json.loads(again.stdout)
    assert rerun["counts"] == {"done": 0, "up-to-date": n_inputs() - len(BROKEN), "failed": len(BROKEN)}
    # a changed option redoes everything; a changed input (or output) redoes that one only
    walk = library / "cmu" / "cmu_12_01_walk.bvh"
    Path(items["cmu/02_01"]["output"]).write_bytes(b"tampered")
    ok = [library / "cmu" / "cmu_12_01_walk.bvh", library / "cmu" / "02_01.bvh", library / "gen" / "chain_0.bvh"]
    data = walk.read_bytes()
    try:
        walk.write_bytes(data + b"\n")       # the same motion, another content hash
        third = json.loads(batch(*ok, "--out-dir", out / "cmu", "--json", "--", "resample", "--fps", 30,
                                 check=0).stdout)
    finally:
        walk.write_bytes(data)
    # (explicit absolute files mirror their names only: out/cmu/NAME.blend, as the first run wrote them)
    assert [i["status"] for i in third["items"]] == ["done", "done", "done"]
    fourth = json.loads(batch(*ok, "--out-dir", out / "cmu", "--json", "--", "resample", "--fps", 24,
                              check=0).stdout)
    assert fourth["counts"]["done"] == 3
    forced = json.loads(batch(ok[0], "--out-dir", out / "cmu", "--json", "--force", "--", "resample", "--fps", 24,
                              check=0).stdout)
    assert forced["counts"] == {"done": 1, "up-to-date": 0, "failed": 0}


def blend_content(path):
    """What a .blend holds, for comparing runs: ``info --json``'s description and every F-curve's keys."""
    bpy = _bpy
    from addon.blender import compat
    from addon.blender.describe import describe_file
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=False)
    data = describe_file(str(path))
    data.pop("file", None)
    keys = {}
    for action in bpy.data.actions:
        for fc in compat.all_fcurves(action):
            co = np.empty(2 * len(fc.keyframe_points))
            fc.keyframe_points.foreach_get("co", co)
            keys[(action.name, fc.data_path, fc.array_index)] = co.tobytes()
    return data, keys


def test_two_orders_give_identical_outputs(library, resampled, tmp_path):
    """One worker takes the files in reverse order (an @LIST): every output is the same as the 2-worker
    folder-order run's: the same blocks, byte for byte, except the fields Blender fills from the running
    process (``blend_file.PROCESS_FIELDS``: session UIDs, screen-edge pointers, uninitialised bytes), which
    differ even between two runs of one file in fresh processes; and the same content (info --json and
    every F-curve's keys, bit for bit)."""
    out, report, _ = resampled
    listing = library / "reversed.txt"
    rels = [str(Path(i["output"]).relative_to(out).with_suffix("")) for i in report["items"]]
    inputs = {str(Path(i["output"]).relative_to(out).with_suffix("")): i["input"] for i in report["items"]}
    listing.write_text("\n".join(os.path.relpath(inputs[r], library) for r in reversed(rels)) + "\n")
    try:
        out2 = tmp_path / "out2"
        rep2 = json.loads(batch(f"@{listing}", "--out-dir", out2, "--jobs", 1, "--json", "--", "resample",
                                "--fps", 30, check=3).stdout)
    finally:
        listing.unlink()
    first = {r: i for r, i in by_rel(report, out).items()}
    second = by_rel(rep2, out2)
    assert sorted(first) == sorted(second)
    for rel, item in first.items():
        assert second[rel]["status"] == item["status"] and second[rel]["error"] == item["error"], rel
        if item["status"] == "done":
            a, b = blend_content(item["output"]), blend_content(second[rel]["output"])
            assert a[0] == b[0], rel
            assert a[1] == b[1], rel
            differing = differing_fields(item["output"], second[rel]["output"], addresses=STABLE_ADDRESSES)
            # 4.x also writes memory addresses in every pointer, and the unused bytes at the end of
            # raw allocations (an F-curve's data path string rounded up to 4 bytes) as they are.
            unexpected = [f for f in differing if not PROCESS_FIELDS.search(f)
                          and (STABLE_ADDRESSES or not (is_pointer(f) or f == "<raw>"))]
            assert unexpected == [], (rel, differing)
    _bpy.ops.wm.read_factory_settings(use_empty=True)


def test_freeze_splice_transition_positions(library, tmp_path, mocap_dir):
    out = tmp_path / "freeze"
    rep = json.loads(batch(library, "--out-dir", out, "--json", "--", "freeze", "--bones", "LeftArm", "--rest",
                           check=3).stdout)
    items = check_report(rep, out, MB + GENERATED)
    assert "LeftArm" in items["cmu/14_37"]["error"]        # the Daz skeleton has no such bone
    out = tmp_path / "splice"
    rep = json.loads(batch(library, "--out-dir", out, "--json", "--", "splice", "--upper",
                           mocap_dir / "cmu-13_26.bvh", "--time", "loop", check=3).stdout)
    items = check_report(rep, out, [m for m in MB if m != "cmu/01_01"])
    assert "'LFingers' is missing" in items["cmu/01_01"]["error"]     # older CMU names than the wave's
    out = tmp_path / "positions"
    rep = json.loads(batch(library, "--out-dir", out, "--json", "--", "positions", "--frames", "1:20",
                           check=3).stdout)
    items = check_report(rep, out, MB + GENERATED, suffix=".npz")
    data = np.load(items["gen/chain_0"]["output"])
    assert data["positions"].shape == (20, 3, 3) and list(data["joints"]) == ["Hips", "Spine1", "LeftArm"]
    out = tmp_path / "transition"
    takes = [library / "cmu" / "cmu_12_01_walk.bvh", library / "cmu" / "02_01.bvh", library / "gen" / "chain_0.bvh"]
    rep = json.loads(batch(*takes, "--out-dir", out, "--json", "--", "transition", "--to",
                           mocap_dir / "02_01.bvh", check=0).stdout)
    status = {Path(i["output"]).name: i["status"] for i in rep["items"]}     # explicit files: names only
    assert status == {"cmu_12_01_walk.blend": "done", "02_01.blend": "done", "chain_0.blend": "done"}


def slow_take(folder, mocap_dir, seconds=50):
    """The walk tiled to ``seconds`` as BVH text (a file that takes a worker a few seconds)."""
    src = (mocap_dir / "cmu_12_01_walk.bvh").read_text().splitlines()
    i = next(k for k, ln in enumerate(src) if ln.startswith("Frame Time"))
    motion = [ln for ln in src[i + 1:] if ln.strip()]
    rows = (motion * (seconds * 120 // len(motion) + 1))[:seconds * 120]
    head = [ln if not ln.startswith("Frames:") else f"Frames: {len(rows)}" for ln in src[:i + 1]]
    (folder / "slow.bvh").write_text("\n".join(head + rows) + "\n")


def run_killing(args, victim, kills):
    """Run a batch with --verbose; kill the worker that starts ``victim`` (the first ``kills`` times)."""
    proc = subprocess.Popen(batch_cmd("--verbose", *args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env(), cwd=REPO)
    lines, killed = [], 0
    for line in proc.stderr:
        lines.append(line)
        if line.startswith("batch: worker ") and line.rstrip().endswith(": " + victim) and killed < kills:
            os.kill(int(line.split()[2].rstrip(":")), signal.SIGKILL)
            killed += 1
    out = proc.stdout.read()
    proc.wait(timeout=120)
    return proc.returncode, json.loads(out) if out.strip() else None, "".join(lines), killed


def test_killed_worker_is_restarted_and_the_file_retried(library, tmp_path, mocap_dir):
    lib = tmp_path / "lib"
    lib.mkdir()
    slow_take(lib, mocap_dir)
    for name in ("02_01", "fairmotion_sinusoidal"):
        shutil.copy(mocap_dir / f"{name}.bvh", lib)
    out = tmp_path / "out"
    args = [lib, "--out-dir", out, "--jobs", 1, "--json", "--", "resample", "--fps", 30]
    # killed once: a new worker retries it, and it is done
    code, rep, err, killed = run_killing(args, "slow.bvh", 1)
    assert killed == 1 and code == 0, err[-3000:]
    assert rep["counts"] == {"done": 3, "up-to-date": 0, "failed": 0}
    assert not leftovers(out)
    # killed twice (with --force): recorded as failed, the batch goes on; a rerun redoes only that file
    code, rep, err, killed = run_killing([*args[:-4], "--force", *args[-4:]], "slow.bvh", 2)
    assert killed == 2 and code == 3, err[-3000:]
    slow = next(i for i in rep["items"] if i["input"].endswith("slow.bvh"))
    assert slow["status"] == "failed" and "killed by signal 9" in slow["error"] and "retried" in slow["error"]
    assert rep["counts"]["done"] == 2 and not leftovers(out)
    # the first run's output is still there, claimed by a pending record: not up to date, not anyone else's
    record = json.loads((out / "slow.blend.motion.json").read_text())
    assert record["output"] == "slow.blend" and record["pending"] and "output_sha256" not in record
    rep = json.loads(batch(*args, check=0).stdout)
    assert {i["status"] for i in rep["items"] if not i["input"].endswith("slow.bvh")} == {"up-to-date"}
    assert next(i for i in rep["items"] if i["input"].endswith("slow.bvh"))["status"] == "done"


def test_interrupted_parent_resumes(library, tmp_path):
    out = tmp_path / "out"
    args = [library, "--out-dir", out, "--jobs", 1, "--", "resample", "--fps", 30]
    proc = subprocess.Popen(batch_cmd(*args), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            env=env(), cwd=REPO)
    done = 0
    for line in proc.stderr:
        if line.startswith("[") and ": done " in line:
            done += 1
            if done == 3:
                proc.send_signal(signal.SIGINT)
                break
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, rest
    assert "interrupted" in rest
    assert not leftovers(out)
    for blend in out.rglob("*.blend"):      # every output that exists is complete: it has its record
        assert Path(str(blend) + ".motion.json").is_file(), blend
    rep = json.loads(batch(*args[:-4], "--json", *args[-4:], check=3).stdout)
    assert rep["counts"]["up-to-date"] >= 3
    assert rep["counts"]["up-to-date"] + rep["counts"]["done"] == n_inputs() - len(BROKEN)


@pytest.fixture
def dask_cluster(tmp_path):
    try:
        import distributed  # noqa: F401
    except ImportError:
        if in_ci():
            pytest.fail("the 'distributed' package is not installed; CI must have it (scripts/setup.sh)")
        pytest.skip("the optional 'distributed' package is not installed (pip install distributed)")
    with local_cluster(2, tmp_path / "dask-logs", env(), tmp_path) as address:
        yield address


def test_dask_run_equals_local_run(library, tmp_path, dask_cluster):
    """Positions as CSV (bytes comparable) through 2 Dask workers and through 2 local workers."""
    local, remote = tmp_path / "local", tmp_path / "dask"
    opts = ["--format", "csv", "--json", "--", "positions", "--frames", "1:30"]
    rep_local = json.loads(batch(library, "--out-dir", local, "--jobs", 2, *opts, check=3).stdout)
    proc = batch(library, "--out-dir", remote, "--scheduler", dask_cluster, *opts, check=3)
    rep_dask = json.loads(proc.stdout)
    assert "with 2 worker(s)" in proc.stderr

    def comparable(rep, out):
        return {rel: (i["status"], i["error"]) for rel, i in by_rel(rep, out).items()}

    assert comparable(rep_local, local) == comparable(rep_dask, remote)
    assert rep_local["counts"] == rep_dask["counts"] and rep_local["counts"]["done"] >= len(MB + GENERATED)
    for rel, item in by_rel(rep_local, local).items():
        if item["status"] == "done":
            assert Path(item["output"]).read_bytes() == (remote / (rel + ".csv")).read_bytes(), rel
