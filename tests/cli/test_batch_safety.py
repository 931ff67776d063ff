"""``motion batch`` never writes what it does not own (issue 17, items 8-14), and answers bad command
lines with one ``error:`` line before any work (items 16, 17): each test is a reproducer of the issue,
run as users run the batch (``python -m addon.cli batch ...`` in a subprocess), on small generated takes.
"""
import contextlib
import json
import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.cli.test_batch import batch, batch_cmd, chain_bvh, env, leftovers, slow_take
from tests.conftest import REPO, _bpy, in_ci

pytestmark = [pytest.mark.skipif(_bpy is None, reason="the batch workers need the bpy module (run scripts/setup.sh)"),
              pytest.mark.bpy_module, pytest.mark.slow]

RESAMPLE = ["--", "resample", "--fps", "30"]


@pytest.fixture
def takes(tmp_path):
    """Three small generated takes: takes/a.bvh, takes/b.bvh, takes/sub/c.bvh."""
    root = tmp_path / "takes"
    (root / "sub").mkdir(parents=True)
    for i, rel in enumerate(["a.bvh", "b.bvh", "sub/c.bvh"]):
        (root / rel).write_text(chain_bvh(30 + 10 * i, 30, i))
    return root


def usage_error(proc):
    """The one ``error:`` line of an exit-2 run, with no traceback."""
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert proc.returncode == 2 and len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    return errors[0]


def snapshot(folder):
    """{relative path: (size, mtime_ns)} of everything under ``folder`` (links not followed)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            out[str(p.relative_to(folder))] = (st.st_size, st.st_mtime_ns)
    return out


# ------------------------------------------------------------------ 8: --report


def test_report_never_overwrites_what_the_batch_reads_or_writes(takes, tmp_path):
    out = tmp_path / "out"
    batch(takes, "--out-dir", out, *RESAMPLE, check=0)
    listing = takes.parent / "list.txt"
    listing.write_text("takes/a.bvh\n")
    upper = takes / "b.bvh"
    protected = [takes / "a.bvh", listing, out / "a.blend", out / "a.blend.motion.json", upper]
    before = {p: p.read_bytes() for p in protected}
    for report in protected:
        proc = batch(takes, f"@{listing}", "--out-dir", out, "--report", report, "--force",
                     "--", "splice", "--upper", upper)
        assert "is a file the batch reads or writes" in usage_error(proc), report
    for report, message in [(tmp_path / "nowhere" / "r.json", "does not exist"), (takes, "is a folder"),
                            (Path("/proc/r.json"), "cannot write in the folder /proc")]:
        assert message in usage_error(batch(takes, "--out-dir", out, "--report", report, "--force", *RESAMPLE))
    assert {p: p.read_bytes() for p in protected} == before
    # written with the permissions a new file gets (here umask 022: 0644), an existing report keeps its own
    report = tmp_path / "r.json"
    batch(takes, "--out-dir", out, "--report", report, *RESAMPLE, check=0)
    assert stat.S_IMODE(report.stat().st_mode) == 0o666 & ~_umask()
    os.chmod(report, 0o640)
    batch(takes, "--out-dir", out, "--report", report, *RESAMPLE, check=0)
    assert stat.S_IMODE(report.stat().st_mode) == 0o640
    assert json.loads(report.read_text())["counts"] == {"done": 0, "up-to-date": 3, "failed": 0}


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ------------------------------------------------------------------ 9: files in --out-dir that are not the batch's


def test_unclaimed_files_are_not_overwritten_without_force(takes, tmp_path):
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    mine = out / "sub" / "c.blend"
    mine.write_bytes(b"the user's own file")
    line = usage_error(batch(takes, "--out-dir", out, *RESAMPLE))
    assert "1 file(s) in --out-dir that no batch wrote" in line and str(mine) in line and "--force" in line
    assert mine.read_bytes() == b"the user's own file" and sorted(snapshot(out)) == ["sub", "sub/c.blend"]
    rep = json.loads(batch(takes, "--out-dir", out, "--force", "--json", *RESAMPLE, check=0).stdout)
    assert rep["counts"]["done"] == 3 and mine.read_bytes()[:7] == b"BLENDER"
    # once written by a batch, the file is claimed: a rerun without --force finds it up to date
    rep = json.loads(batch(takes, "--out-dir", out, "--json", *RESAMPLE, check=0).stdout)
    assert rep["counts"]["up-to-date"] == 3


def test_out_dir_contents_and_earlier_outputs_are_never_inputs(takes, tmp_path):
    """An out-dir inside the input tree, and an earlier batch's outputs (.blend with a sidecar) in it."""
    first = takes / "results"
    batch(takes, "--out-dir", first, *RESAMPLE, check=0)
    assert sorted(p.name for p in first.rglob("*.blend")) == ["a.blend", "b.blend", "c.blend"]
    second = takes / "results2"
    rep = json.loads(batch(takes, "--out-dir", second, "--json", *RESAMPLE, check=0).stdout)
    assert sorted(i["input"] for i in rep["items"]) == sorted(str(takes / r) for r in ("a.bvh", "b.bvh", "sub/c.bvh"))
    reasons = {Path(s["input"]).relative_to(takes).as_posix(): s["reason"] for s in rep["skipped"]}
    assert sorted(reasons) == ["results/a.blend", "results/b.blend", "results/sub/c.blend"]
    assert all("output of an earlier batch" in r for r in reasons.values())
    # a file named explicitly inside --out-dir is left out too
    rep = json.loads(batch(takes / "a.bvh", second / "a.blend", "--out-dir", second, "--json", *RESAMPLE,
                           check=0).stdout)
    assert [i["input"] for i in rep["items"]] == [str(takes / "a.bvh")]
    assert "in --out-dir" in rep["skipped"][0]["reason"] or "earlier batch" in rep["skipped"][0]["reason"]


def test_symlinks_out_of_out_dir_are_refused(takes, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    victim = elsewhere / "victim.blend"
    victim.write_bytes(b"not the batch's")
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(elsewhere, out / "sub")                 # takes/sub/c.bvh would write out/sub/c.blend
    assert "leads out of --out-dir through a symbolic link" in usage_error(batch(takes, "--out-dir", out, *RESAMPLE))
    os.unlink(out / "sub")
    os.symlink(victim, out / "a.blend")
    line = usage_error(batch(takes, "--out-dir", out, "--force", *RESAMPLE))
    assert "a.blend leads out of --out-dir" in line and str(victim) in line
    assert victim.read_bytes() == b"not the batch's" and sorted(p.name for p in elsewhere.iterdir()) == ["victim.blend"]


# ------------------------------------------------------------------ 10: one batch at a time on an --out-dir


def test_a_second_batch_on_the_same_out_dir_is_refused(takes, tmp_path, mocap_dir):
    slow_take(takes, mocap_dir, seconds=40)
    out = tmp_path / "out"
    first = subprocess.Popen(batch_cmd(takes, "--out-dir", out, "--jobs", 1, *RESAMPLE), stderr=subprocess.PIPE,
                             stdout=subprocess.DEVNULL, text=True, env=env(), cwd=REPO)
    try:
        for line in first.stderr:
            if " to do with " in line:
                break
        lock = out / ".motion-batch.lock"
        assert lock.read_text().split()[0] == str(first.pid)
        # The first batch is paused while the second starts (it holds its lock, stopped): an idle machine
        # finished the 40 s take before a second Python came up, and the second found every output made.
        os.kill(first.pid, signal.SIGSTOP)
        try:
            line = usage_error(batch(takes, "--out-dir", out, *RESAMPLE))
        finally:
            os.kill(first.pid, signal.SIGCONT)
        assert f"another batch (pid {first.pid} on " in line and str(out) in line
        rest = first.stderr.read()
        assert first.wait(timeout=300) == 0, rest
    finally:
        if first.poll() is None:
            first.kill()
    assert not lock.exists() and not leftovers(out)
    # a lock file left by a batch that was killed (its pid gone, its flock released with it) is taken over
    lock.write_text("999999999 somewhere\n")
    rep = json.loads(batch(takes, "--out-dir", out, "--json", *RESAMPLE, check=0).stdout)
    assert rep["counts"]["up-to-date"] == 4 and not lock.exists()


# ------------------------------------------------------------------ 11: the recipe has every import option


def test_every_import_option_is_in_the_recipe(takes, tmp_path):
    out = tmp_path / "out"
    batch(takes / "a.bvh", "--out-dir", out, *RESAMPLE, check=0)
    recipe = json.loads((out / "a.blend.motion.json").read_text())["recipe"]["options"]
    assert {k: recipe[k] for k in ("bvh_scale", "fbx_scale", "fbx_bone_axes", "fbx_auto_bone_orientation")} == \
        {"bvh_scale": 1.0, "fbx_scale": 1.0, "fbx_bone_axes": "Y,X", "fbx_auto_bone_orientation": False}
    first = (out / "a.blend").read_bytes()
    for flags in (["--bvh-scale", "2"], ["--fbx-scale", "0.01"], ["--fbx-bone-axes", "-Z,X"],
                  ["--fbx-auto-bone-orientation"]):
        rep = json.loads(batch(takes / "a.bvh", "--out-dir", out, "--json", "--", "resample", "--fps", "30", *flags,
                               check=0).stdout)
        assert rep["counts"]["done"] == 1, flags           # not "up-to-date": the import differs
    assert (out / "a.blend").read_bytes() != first       # (--bvh-scale 2 changed the result)


# ------------------------------------------------------------------ 13: what is not a regular file


def test_fifos_sockets_and_devices_are_skipped_with_a_reason(takes, tmp_path):
    os.mkfifo(takes / "fifo.bvh")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(takes / "sock.bvh"))
    os.symlink("/dev/zero", takes / "zero.bvh")
    try:
        proc = subprocess.run(batch_cmd(takes, "--out-dir", tmp_path / "out", "--json", *RESAMPLE), capture_output=True,
                              text=True, env=env(), cwd=REPO, timeout=120)
    finally:
        sock.close()
    assert proc.returncode == 0, proc.stderr[-2000:]
    rep = json.loads(proc.stdout)
    assert rep["counts"] == {"done": 3, "up-to-date": 0, "failed": 0}
    assert {Path(s["input"]).name: s["reason"] for s in rep["skipped"]} == {
        "fifo.bvh": "skipped: not a regular file (a FIFO)", "sock.bvh": "skipped: not a regular file (a socket)",
        "zero.bvh": "skipped: not a regular file (a device)"}
    assert "fifo.bvh: skipped: not a regular file (a FIFO)" in proc.stderr


# ------------------------------------------------------------------ 13: a worker killed while it starts


def _worker_pids(parent):
    """The worker processes the batch ``parent`` started (children running addon/cli/worker.py)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        with contextlib.suppress(OSError):
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) == parent and b"worker.py" in Path(f"/proc/{entry}/cmdline").read_bytes():
                pids.append(int(entry))
    return pids


def _kill_starting_workers(proc, kills):
    """Kill the first ``kills`` worker processes of ``proc`` as soon as they appear (while they import bpy)."""
    killed = set()
    while proc.poll() is None and len(killed) < kills:
        for pid in _worker_pids(proc.pid):
            if pid not in killed and len(killed) < kills:
                os.kill(pid, signal.SIGKILL)
                killed.add(pid)
        time.sleep(0.01)
    return len(killed)


@pytest.mark.parametrize("kills, status", [(1, "done"), (2, "failed")])
def test_a_worker_killed_while_starting_is_retried_then_recorded(takes, tmp_path, kills, status):
    out = tmp_path / "out"
    proc = subprocess.Popen(batch_cmd(takes / "a.bvh", "--out-dir", out, "--jobs", 1, "--report", tmp_path / "r.json",
                                      *RESAMPLE), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env(), cwd=REPO)
    killed = _kill_starting_workers(proc, kills)
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == (0 if status == "done" else 3), err[-2000:]
    assert killed == kills
    item = json.loads((tmp_path / "r.json").read_text())["items"][0]
    assert item["status"] == status, item
    if status == "failed":
        assert item["error"].count("could not start") == 2 and "killed by signal 9" in item["error"]
        assert not (out / "a.blend.motion.json").exists()
    assert not leftovers(out)


# ------------------------------------------------------------------ 14: Blender's own temporary of a killed save


def _kill_during_save(proc, folder, victim):
    """SIGKILL ``victim()`` (a pid) as soon as Blender's save temporary (``...blend@``) shows in ``folder``."""
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:
        with contextlib.suppress(FileNotFoundError):
            if any(name.endswith(".blend@") for name in os.listdir(folder)):
                os.kill(victim(), signal.SIGKILL)
                return True
        time.sleep(0.002)
    return False


def test_a_kill_during_the_save_leaves_nothing_in_batch(takes, tmp_path, mocap_dir):
    slow_take(takes, mocap_dir, seconds=60)
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen(batch_cmd(takes / "slow.bvh", "--out-dir", out, "--jobs", 1, "--json", "--", "resample",
                                      "--fps", "120"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env(), cwd=REPO)
    holder = threading.Thread(target=proc.stderr.read, daemon=True)    # keep the pipe drained
    holder.start()
    assert _kill_during_save(proc, out, lambda: _worker_pids(proc.pid)[0])
    rep = json.loads(proc.stdout.read())
    assert proc.wait(timeout=120) == 0
    assert rep["items"][0]["status"] == "done"        # retried in a new worker
    assert sorted(p.name for p in out.iterdir()) == ["slow.blend", "slow.blend.motion.json"]


def test_a_kill_during_the_save_is_cleaned_by_the_next_cli_run(takes, tmp_path, mocap_dir):
    slow_take(takes, mocap_dir, seconds=60)
    out = tmp_path / "out"
    out.mkdir()
    cmd = [sys.executable, "-m", "addon.cli", "resample", takes / "slow.bvh", "--fps", "120", "-o", out / "o.blend"]
    proc = subprocess.Popen(list(map(str, cmd)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env(),
                            cwd=REPO)
    assert _kill_during_save(proc, out, lambda: proc.pid)
    proc.wait(timeout=60)
    left = sorted(p.name for p in out.iterdir())
    assert any(n.endswith(".blend@") for n in left) and (out / "o.blend") not in list(out.iterdir()), left
    big = max((out / n).stat().st_size for n in left)
    subprocess.run(list(map(str, cmd)), check=True, capture_output=True, env=env(), cwd=REPO, timeout=300)
    assert sorted(p.name for p in out.iterdir()) == ["o.blend"], big


# ------------------------------------------------------------------ 12: Dask


@pytest.fixture
def distributed_module():
    try:
        import distributed
    except ImportError:
        if in_ci():
            pytest.fail("the 'distributed' package is not installed; CI must have it (scripts/setup.sh)")
        pytest.skip("the optional 'distributed' package is not installed (pip install distributed)")
    return distributed


@pytest.fixture
def cluster_elsewhere(tmp_path, distributed_module):
    """A scheduler without the repository on its path and two workers, all running in another folder that
    holds decoys under the names the batch is given relatively (takes/a.bvh, takes/b.bvh, takes/sub/c.bvh)."""
    from tests.dask_local import local_cluster
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "takes" / "sub").mkdir(parents=True)
    for rel in ("a.bvh", "b.bvh", "sub/c.bvh"):
        (elsewhere / "takes" / rel).write_text(chain_bvh(200, 60, 3.0))
    bare = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    procs = []
    with local_cluster(2, tmp_path / "dask-logs", env(), elsewhere, scheduler_env=bare, procs=procs) as address:
        yield address, elsewhere, procs


def _run_in(cwd, *args, timeout=300):
    return subprocess.run(batch_cmd(*args), capture_output=True, text=True, env=env(), cwd=cwd, timeout=timeout)


def test_dask_gets_absolute_paths_and_the_scheduler_needs_no_repository(takes, tmp_path, cluster_elsewhere):
    address, elsewhere, _procs = cluster_elsewhere
    before = snapshot(elsewhere)
    proc = _run_in(tmp_path, "takes", "--out-dir", "out", "--scheduler", address, "--json", "--", "splice",
                   "--upper", "takes/b.bvh", "--root-bone", "Spine1")
    assert proc.returncode == 0, proc.stderr[-3000:]
    rep = json.loads(proc.stdout)
    assert rep["counts"] == {"done": 3, "up-to-date": 0, "failed": 0}
    from addon.cli.worker import sha256_file
    for rel in ("a", "b", "sub/c"):
        record = json.loads((tmp_path / "out" / f"{rel}.blend.motion.json").read_text())["recipe"]
        assert record["input_sha256"] == sha256_file(takes / f"{rel}.bvh")        # the batch's file, not the decoy
    assert snapshot(elsewhere) == before        # nothing was written (or edited) where the workers run


def _start_slow(tmp_path, address, takes, mocap_dir, n=8):
    """A batch of ``n`` 60 s takes on the cluster, returned once the first is done (the next ones run)."""
    slow_take(takes, mocap_dir, seconds=60)
    for i in range(n):
        os.link(takes / "slow.bvh", takes / f"slow{i}.bvh")
    out = tmp_path / "out"
    proc = subprocess.Popen(batch_cmd(*[takes / f"slow{i}.bvh" for i in range(n)], "--out-dir", out, "--scheduler",
                                      address, *RESAMPLE), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env=env(), cwd=REPO)
    for line in proc.stderr:
        if line.startswith("[1/"):
            break
    return proc, out


def _nothing_written_afterwards(out, seconds=12):
    settled = snapshot(out) if out.exists() else {}
    time.sleep(seconds)
    after = snapshot(out) if out.exists() else {}
    assert after == settled, (settled, after)
    assert not [n for n in after if Path(n).name.startswith(".")]
    for name in after:                      # every output there is claimed by its sidecar: complete, or
        if name.endswith(".blend"):         # pending when the task wrote it as the scheduler died (redone on resume)
            record = json.loads((out / (name + ".motion.json")).read_text())
            assert record["output"] == name and (record.get("output_sha256") or record.get("pending")), record


def test_dask_tasks_stop_writing_after_ctrl_c(takes, tmp_path, mocap_dir, cluster_elsewhere):
    address, _elsewhere, _procs = cluster_elsewhere
    proc, out = _start_slow(tmp_path, address, takes, mocap_dir)
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, rest
    assert "interrupted" in rest and "Traceback" not in rest
    _nothing_written_afterwards(out)


def test_dask_tasks_stop_writing_when_the_scheduler_dies(takes, tmp_path, mocap_dir, cluster_elsewhere):
    address, _elsewhere, procs = cluster_elsewhere
    proc, out = _start_slow(tmp_path, address, takes, mocap_dir)
    os.killpg(procs[0].pid, signal.SIGKILL)
    rest = proc.stderr.read()
    code = proc.wait(timeout=120)
    assert code == 3, rest
    assert "Traceback" not in rest and "the Dask task failed" in rest
    _nothing_written_afterwards(out)


@pytest.mark.parametrize("reply", [b"HTTP/1.0 200 OK\r\nContent-Length: 5\r\n\r\nhello", None])
def test_a_port_that_is_no_dask_scheduler_fails_within_the_timeout(takes, tmp_path, distributed_module, reply):
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held = []

    def answer():
        with contextlib.suppress(OSError):
            while True:
                conn, _ = server.accept()
                held.append(conn)
                if reply is not None:
                    conn.sendall(reply)
    threading.Thread(target=answer, daemon=True).start()
    t0 = time.monotonic()
    try:
        proc = batch(takes, "--out-dir", tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{server.getsockname()[1]}",
                     *RESAMPLE)
    finally:
        server.close()
    elapsed = time.monotonic() - t0
    line = usage_error(proc)
    assert "did not answer as a Dask scheduler" in line or "cannot reach the Dask scheduler" in line
    assert elapsed < 30, elapsed          # bpy's start-up, then the 10 s timeout at most
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ 16, 17: usage errors before any work


def test_usage_errors_before_any_work(takes, tmp_path):
    out = tmp_path / "out"
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    cases = [
        (["--out-dir", blocker / "out"], RESAMPLE, "cannot be made: " + str(blocker) + " is not a folder"),
        (["--out-dir", "/proc/motion/out"], RESAMPLE, "cannot be made: the folder /proc is not writable"),
        (["--out-dir", out, "--scheduler", "htp://127.0.0.1:8786"], RESAMPLE, "--scheduler expects an address"),
        (["--out-dir", out, "--scheduler", "tcp://127.0.0.1:70000"], RESAMPLE, "port must be between 1 and 65535"),
        (["--out-dir", out], ["--", "resample", "--fps", "30", "--fbx-bone-axes", "Y"],
         "--fbx-bone-axes expects two axes, PRIMARY,SECONDARY (such as Y,X or -Z,X), got 'Y'"),
        (["--out-dir", out], ["--", "resample", "--fps", "30", "--fbx-bone-axes", "-Z,Z"], "must differ"),
        (["--out-dir", out], ["--", "resample", "--fps", "30", "--fbx-scale", "0"], "import scale must be between"),
    ]
    for args, command, message in cases:
        t0 = time.monotonic()
        proc = batch(takes, *args, *command)
        assert message in usage_error(proc), (args, command)
        assert time.monotonic() - t0 < 20, (args, "hangs")
    proc = subprocess.run(batch_cmd(takes, "--out-dir", out, *RESAMPLE), capture_output=True, text=True,
                          env=dict(env(), MOTION_TOOLKIT_BLENDER=str(tmp_path / "blender")), cwd=REPO, timeout=120)
    assert f"MOTION_TOOLKIT_BLENDER names {tmp_path / 'blender'}, which is not a file" in usage_error(proc)
    assert not out.exists() and not (blocker.parent / "out").exists()


def test_list_with_a_bom_and_inputs_starting_with_a_dash(takes, tmp_path):
    listing = takes / "takes.txt"
    listing.write_bytes("\ufeffa.bvh\r\nsub/c.bvh\r\n".encode("utf-8"))    # Windows Notepad's UTF-8
    out = tmp_path / "out"
    rep = json.loads(batch(f"@{listing}", "--out-dir", out, "--json", *RESAMPLE, check=0).stdout)
    assert sorted(Path(i["output"]).relative_to(out).as_posix() for i in rep["items"]) == ["a.blend", "sub/c.blend"]
    (takes / "a.bvh").rename(takes / "-a.bvh")
    proc = subprocess.run(batch_cmd("-a.bvh", "--out-dir", out, "--json", *RESAMPLE), capture_output=True, text=True,
                          env=env(), cwd=takes, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert [Path(i["output"]).name for i in json.loads(proc.stdout)["items"]] == ["-a.blend"]
    assert (out / "-a.blend").is_file()


def test_ctrl_c_while_planning_is_one_line(tmp_path):
    """A library of 3000 small files: Ctrl+C while the batch walks and hashes them."""
    takes = tmp_path / "big"
    takes.mkdir()
    text = chain_bvh(3, 30, 0)
    for i in range(3000):
        (takes / f"t{i:04d}.bvh").write_text(text)
    proc = subprocess.Popen(batch_cmd(takes, "--out-dir", tmp_path / "out", *RESAMPLE), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=env(), cwd=REPO)
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, err[-2000:]
    assert "Traceback" not in err and "interrupted" in err.strip().splitlines()[-1], err[-2000:]
