"""The add-on in a real Blender binary: Debian's Blender 4.3.2 (Python 3.13, numpy 2.2)
in the chroot of scripts/blender-chroot.sh, next to the PyPI bpy modules.

* the built extension installed with ``blender --command extension install-file`` and
  its ``blender --command motion`` CLI;
* ``scripts/motion_cli.py`` in the real binary gives the same F-curves as
  ``python -m addon.cli`` on bpy 5.0.1;
* the GUI under Xvfb: Sidebar > Motion > Resample clicked with xdotool, then undone and redone;
* files across versions: 4.2 (legacy actions) -> 5.0.1 / 4.3.2, 4.3.2 / 4.5 -> 5.0.1,
  5.0.1 -> 4.5, and 5.0 files refused by 4.2 / 4.3 with one clear error line.

Every test is marked ``real_blender``. Without a usable chroot they skip with the
reason from ``scripts/blender-chroot.sh check``; under CI=true only when the
machine cannot make one (not root, no unshare/debootstrap, no network).
Everything a Blender run writes goes to a per-test dir in the host /tmp (which the
chroot shares): HOME, TMPDIR, BLENDER_USER_RESOURCES and the outputs.
"""
import concurrent.futures
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from addon.core.edits import specs
from tests.conftest import REPO, in_ci

pytestmark = pytest.mark.real_blender

CHROOT_SH = REPO / "scripts" / "blender-chroot.sh"
MOTION_CLI = REPO / "scripts" / "motion_cli.py"
WALK_WAVE = REPO / "sample_blends" / "humanoid_walk_wave.blend"
JUMP = REPO / "sample_blends" / "keyframed_jump.blend"
ARTIFACTS = REPO / "out" / "test-artifacts"
VENVS = Path(os.environ.get("MOTION_TOOLKIT_VENVS", Path.home() / ".cache" / "motion-toolkit" / "venvs"))
MODULE = "bl_ext.user_default.motion_toolkit"
GUI_SCREEN = (1280, 800)
# Time limits are generous bases (what a busy 2-core machine needs, with room) times time_factor(),
# so a slow machine waits longer instead of failing: every wait polls for the state it waits for
# and a limit is only the point where waiting longer would not help.
GUI_TIMEOUT = 300  # s, one whole GUI run before time_factor() (the script inside gives up 20 s earlier)


def time_factor(env=None, load=None, cpus=None):
    """MOTION_TOOLKIT_TIME_FACTOR (a number >= 1), else the 1-minute load per core, between 1 and 10."""
    env = os.environ.get("MOTION_TOOLKIT_TIME_FACTOR", "") if env is None else env
    if env.strip():
        try:
            factor = float(env)
        except ValueError:
            factor = float("nan")
        if not factor >= 1.0 or factor == float("inf"):
            raise ValueError(f"MOTION_TOOLKIT_TIME_FACTOR must be a number >= 1, got {env!r}")
        return factor
    load = os.getloadavg()[0] if load is None else load
    return min(10.0, max(1.0, load / (cpus or os.cpu_count() or 1)))


def limit(seconds, factor=None):
    """``seconds`` on an idle machine, scaled for this one as loaded now (``time_factor()``)."""
    return seconds * (time_factor() if factor is None else factor)
# Words in check's/setup's reason meaning "this machine cannot make a chroot" (skip even in CI).
CANNOT_MAKE = ("cannot chroot", "not root", "unshare", "debootstrap", "network")
# File headers: "BLENDER-v402" (4.x: 8-byte pointers, little endian, version 402) and the
# 5.0 format "BLENDER17-01v0500" that Blender 4.x cannot read.
HEADER_4X = b"BLENDER-v"
HEADER_50 = b"BLENDER17-01v05"


# --------------------------------------------------------------------------- fixtures and helpers

def _check():
    proc = subprocess.run(["bash", str(CHROOT_SH), "check"], capture_output=True, text=True, timeout=60)
    lines = (proc.stdout + proc.stderr).strip().splitlines()
    return proc.returncode, (lines[-1] if lines else f"check exited {proc.returncode}")


@pytest.fixture(scope="session")
def chroot():
    """The Blender 4.3.2 chroot, set up if needed (idempotent; ~1 min the first time)."""
    rc, why = _check()
    setup_said = ""
    if rc != 0 and not why.startswith("cannot chroot"):
        setup = subprocess.run(["bash", str(CHROOT_SH), "setup"], capture_output=True, text=True, timeout=1800)
        if setup.returncode != 0:
            lines = setup.stderr.strip().splitlines()
            setup_said = lines[-1] if lines else f"setup exited {setup.returncode}"
        rc, why = _check()
    if rc != 0:
        reason = why + (f" (setup: {setup_said})" if setup_said else "")
        if in_ci() and not any(word in reason for word in CANNOT_MAKE):
            pytest.fail(f"CI can make the Blender chroot but it is not usable: {reason}")
        pytest.skip(reason)
    return CHROOT_SH


def venv_python(version):
    """The python of scripts/setup.sh's venv for bpy ``version``, or skip."""
    venv = VENVS / f"bpy-{version}"
    python = venv / "bin" / "python"
    if not (python.is_file() and (venv / ".ready").is_file()):
        pytest.skip(f"no bpy {version} venv at {venv} (run: scripts/setup.sh {version})")
    return python


def _kill_group(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def run(cmd, env, timeout=120, cwd=REPO):
    """Run cmd in its own process group (killed as a whole after ``limit(timeout)``); text output."""
    timeout = limit(timeout)
    proc = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=cwd, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        out, err = proc.communicate()
        raise AssertionError(f"timed out after {timeout} s: {cmd}\n{out[-2000:]}\n{err[-2000:]}") from None
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def ok(proc):
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.args}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def parallel(*calls):
    """Run zero-argument callables concurrently; their results in order (the first exception re-raised)."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, len(calls))) as pool:
        return [f.result() for f in [pool.submit(c) for c in calls]]


class Box:
    """A per-test directory in the host /tmp with HOME, TMPDIR and BLENDER_USER_RESOURCES for every run."""

    def __init__(self, root):
        self.root = root
        for sub in ("home", "tmp", "user", "out"):
            (root / sub).mkdir()
        self.out = root / "out"
        self.env = dict(os.environ, HOME=str(root / "home"), TMPDIR=str(root / "tmp"),
                        BLENDER_USER_RESOURCES=str(root / "user"), OPENBLAS_NUM_THREADS="1")
        self.env.pop("PYTHONPATH", None)

    # The real Blender 4.3.2 ------------------------------------------------
    def blender(self, *args, timeout=120):
        return run(["bash", CHROOT_SH, "blender", *args], self.env, timeout)

    def motion_cli(self, *args, timeout=120):
        """scripts/motion_cli.py in the real binary; --python-exit-code 1 so a crash is not exit 0."""
        return self.blender("--background", "--factory-startup", "--python-exit-code", "1",
                            "--python", MOTION_CLI, "--", *args, timeout=timeout)

    # The PyPI bpy modules ---------------------------------------------------
    def bpy_env(self, version):
        user = self.root / f"user-bpy-{version}"
        user.mkdir(exist_ok=True)
        return dict(self.env, BLENDER_USER_RESOURCES=str(user))

    def bpy_cli(self, version, *args, timeout=120):
        return run([venv_python(version), "-m", "addon.cli", *args], self.bpy_env(version), timeout)

    def bpy_script(self, version, code, *args, timeout=120):
        script = self.root / f"script-{abs(hash(code))}.py"
        if not script.exists():
            script.write_text(code)
        return run([venv_python(version), script, *args], self.bpy_env(version), timeout)


@pytest.fixture
def box(chroot):
    root = Path(tempfile.mkdtemp(prefix="mt-rb-", dir="/tmp"))
    yield Box(root)
    shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(scope="module")
def module_box(chroot):
    root = Path(tempfile.mkdtemp(prefix="mt-rb-", dir="/tmp"))
    yield Box(root)
    shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(scope="session")
def ext_zip(chroot):
    """The zip of scripts/build_extension.sh, in a dir the chroot sees (host /tmp)."""
    out = Path(tempfile.mkdtemp(prefix="mt-rb-dist-", dir="/tmp"))
    env = dict(os.environ)
    try:
        import bpy  # noqa: F401 - the test's own bpy module builds it when there is one
        env["MOTION_TOOLKIT_BUILD_PYTHON"] = sys.executable
    except ImportError:
        pass
    proc = ok(run(["bash", REPO / "scripts" / "build_extension.sh", out], env))
    zip_path = Path(proc.stdout.strip().splitlines()[-1])
    assert zip_path.is_file()
    yield zip_path
    shutil.rmtree(out, ignore_errors=True)


@pytest.fixture(scope="session")
def samples():
    missing = [p.name for p in (WALK_WAVE, JUMP) if not p.is_file()]
    if missing:
        msg = f"sample files missing: {missing} (run scripts/make_samples.py)"
        if in_ci():
            pytest.fail(msg)
        pytest.skip(msg)
    return WALK_WAVE, JUMP


def error_lines(proc):
    return [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.startswith("error:")]


def one_error(proc):
    """Exit 2, exactly one 'error: ...' line and no traceback; returns that line."""
    lines = error_lines(proc)
    assert proc.returncode == 2, f"exit {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    assert len(lines) == 1, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    return lines[0]


def header(path):
    with open(path, "rb") as fh:
        return fh.read(17)


# Reads .blend files with any bpy module and dumps what the comparisons need as JSON.
DUMP = r'''
import json, sys
import bpy
sys.path.insert(0, REPO)
from addon.blender import compat

out = {}
for path in sys.argv[2:]:
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    scene = bpy.context.scene
    arms = {ob.name: (ob.animation_data.action.name if ob.animation_data and ob.animation_data.action else None)
            for ob in bpy.data.objects if ob.type == "ARMATURE"}
    actions = {}
    for action in bpy.data.actions:
        curves = {}
        for fc in compat.all_fcurves(action):
            co = [0.0] * (2 * len(fc.keyframe_points))
            fc.keyframe_points.foreach_get("co", co)
            curves[f"{fc.data_path}[{fc.array_index}]"] = {
                "co": co, "interpolation": sorted({k.interpolation for k in fc.keyframe_points})}
        actions[action.name] = {"curves": curves, "fake_user": action.use_fake_user,
                                "frame_range": list(action.frame_range),
                                "markers": sorted([m.name, m.frame] for m in action.pose_markers)}
    out[path] = {"saved_by": list(bpy.data.version), "fps": scene.render.fps / scene.render.fps_base,
                 "frames": [scene.frame_start, scene.frame_end], "armatures": arms, "actions": actions}
with open(sys.argv[1], "w") as fh:
    json.dump(out, fh)
'''.replace("REPO", repr(str(REPO)))


def dump(box, version, *paths):
    target = box.root / f"dump-{time.monotonic_ns()}.json"
    ok(box.bpy_script(version, DUMP, target, *paths))
    data = json.loads(target.read_text())
    return [data[str(p)] for p in paths]


def assert_same_actions(a, b, atol=1e-5):
    assert a["armatures"] == b["armatures"]
    assert a["fps"] == pytest.approx(b["fps"]) and a["frames"] == b["frames"]
    assert sorted(a["actions"]) == sorted(b["actions"])
    for name, act in a["actions"].items():
        other = b["actions"][name]
        assert act["fake_user"] == other["fake_user"], name
        assert act["frame_range"] == pytest.approx(other["frame_range"]), name
        assert act["markers"] == other["markers"], name
        assert sorted(act["curves"]) == sorted(other["curves"]), name
        for key, curve in act["curves"].items():
            co, co2 = np.array(curve["co"]).reshape(-1, 2), np.array(other["curves"][key]["co"]).reshape(-1, 2)
            assert co.shape == co2.shape, (name, key)
            np.testing.assert_allclose(co, co2, atol=atol, rtol=0, err_msg=f"{name} {key}")
            assert curve["interpolation"] == other["curves"][key]["interpolation"], (name, key)


def positions(path):
    data = np.load(path)
    return data["positions"], list(data["joints"]), data["frames"]


# --------------------------------------------------------------------------- a. installed extension

INSTALLED_EXPR = r'''
import json, sys, bpy
mod = sys.modules.get("MODULE")
print("MOTION-STATE=" + json.dumps({
    "addons": [a.module for a in bpy.context.preferences.addons],
    "file": getattr(mod, "__file__", None),
    "operators": sorted(dir(bpy.ops.motion)),
    "scene_settings": hasattr(bpy.types.Scene, "motion_toolkit")}))
'''.replace("MODULE", MODULE)


def installed_state(box):
    proc = ok(box.blender("--background", "--python-exit-code", "1", "--python-expr", INSTALLED_EXPR))
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("MOTION-STATE="))
    return json.loads(line.split("=", 1)[1])


def install(box, ext_zip):
    proc = ok(box.blender("--command", "extension", "install-file", "-r", "user_default", "-e", ext_zip))
    assert 'Installed "motion_toolkit"' in proc.stdout + proc.stderr
    return proc


def test_install_file_enables_extension_and_command_motion(box, ext_zip, samples):
    install(box, ext_zip)
    state = installed_state(box)
    assert MODULE in state["addons"]
    assert state["file"] == str(box.root / "user" / "extensions" / "user_default" / "motion_toolkit" / "__init__.py")
    assert state["operators"] == sorted(s.operator for s in specs()) and state["scene_settings"]

    proc = ok(box.blender("--command", "motion", "info", WALK_WAVE, "--json"))
    data = json.loads(proc.stdout)  # all of stdout: Blender's own messages go to stderr
    assert data["scene"]["effective_fps"] == 120
    assert [a["name"] for a in data["armatures"]] == ["Humanoid"] and data["armatures"][0]["action"] == "Walk"
    assert {a["name"] for a in data["actions"]} == {"Walk", "Wave"}

    out = box.out / "walk30.blend"
    proc = ok(box.blender("--command", "motion", "resample", WALK_WAVE, "--fps", "30", "-o", out, "--json"))
    assert json.loads(proc.stdout)["action"] == "Walk_30fps" and header(out).startswith(HEADER_4X + b"403")
    line = one_error(box.blender("--command", "motion", "freeze", WALK_WAVE, "--bones", "Nope", "--frame", "1",
                                 "-o", box.out / "never.blend"))
    assert "Nope" in line and not (box.out / "never.blend").exists()


def test_command_motion_batch_runs_blender_workers(box, ext_zip, mocap_dir):
    """``blender --command motion batch``: the workers are Blender 4.3.2 binaries running the
    installed extension's worker script; a corrupt take fails alone (exit 3) and each result
    equals the single-file command's in the same binary. (Not the bpy 5.0.1 module's: Blender's
    BVH importer changed between them, 02_01's spine bones come out with other rests.)"""
    install(box, ext_zip)
    library = box.root / "library"
    (library / "session").mkdir(parents=True)
    for name in ("cmu_12_01_walk.bvh", "02_01.bvh"):
        shutil.copy(mocap_dir / name, library / "session" / name)
    (library / "corrupt.bvh").write_text("HIERARCHY\nROOT Hips\n{ nonsense\n")
    out = box.out / "batch"
    proc = box.blender("--command", "motion", "batch", library, "--out-dir", out, "--jobs", "2", "--json", "-v",
                       "--", "resample", "--fps", "30", timeout=300)
    assert proc.returncode == 3, proc.stdout[-2000:] + proc.stderr[-3000:]
    report = json.loads(proc.stdout)
    assert report["counts"] == {"done": 2, "up-to-date": 0, "failed": 1}, report["counts"]
    failed = [i for i in report["items"] if i["status"] == "failed"]
    assert failed[0]["input"].endswith("corrupt.bvh") and "cannot import corrupt.bvh" in failed[0]["error"]
    assert "(Blender 4.3.2)" in proc.stderr      # the workers' hello: the binary, not a bpy module
    made = sorted(p.relative_to(out) for p in out.rglob("*.blend"))
    assert made == [Path("session/02_01.blend"), Path("session/cmu_12_01_walk.blend")]
    assert all(header(out / p).startswith(HEADER_4X + b"403") for p in made)
    for p in made:
        single = box.out / p.name
        ok(box.blender("--command", "motion", "resample", library / p.with_suffix(".bvh"), "--fps", "30",
                       "-o", single))
        a, b = dump(box, "5.0.1", out / p, single)
        assert_same_actions(a, b, atol=0)


def test_factory_startup_does_not_load_the_extension(box, ext_zip):
    install(box, ext_zip)
    proc = ok(box.blender("--background", "--factory-startup", "--python-exit-code", "1",
                          "--python-expr", INSTALLED_EXPR))
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("MOTION-STATE="))
    assert MODULE not in json.loads(line.split("=", 1)[1])["addons"]


def test_real_blender_builds_the_same_zip(box, ext_zip):
    """Blender 4.3.2's own `extension build` and `validate` accept the manifest and pick the same files."""
    dist = box.out / "dist43"
    dist.mkdir()
    ok(box.blender("--command", "extension", "build", "--source-dir", REPO, "--output-dir", dist))
    built = dist / ext_zip.name
    ok(box.blender("--command", "extension", "validate", built))
    with zipfile.ZipFile(built) as a, zipfile.ZipFile(ext_zip) as b:
        assert sorted(a.namelist()) == sorted(b.namelist())


# --------------------------------------------------------------------------- b. motion_cli.py vs bpy module

EDITS = {
    "resample": ["resample", WALK_WAVE, "--fps", "30"],
    "resample-bezier-cubic": ["resample", JUMP, "--fps", "60", "--method", "cubic"],
    "freeze-world": ["freeze", WALK_WAVE, "--bones", "LeftArm,RightUpLeg", "--frame", "40", "--space", "world",
                     "--blend", "5", "--range", "20:120"],
    "splice": ["splice", WALK_WAVE, "--upper", "Wave", "--space", "heading", "--time", "loop"],
}


@pytest.mark.parametrize("edit", sorted(EDITS))
def test_motion_cli_in_blender_43_matches_bpy_50(box, samples, edit):
    args = EDITS[edit]
    out43, out50 = box.out / "out43.blend", box.out / "out50.blend"
    p43, p50 = parallel(lambda: box.motion_cli(*args, "-o", out43, "--json"),
                        lambda: box.bpy_cli("5.0.1", *args, "-o", out50, "--json"))
    ok(p43), ok(p50)
    j43 = json_line(p43)
    j50 = json.loads(p50.stdout)  # the bpy module: stdout is exactly the JSON
    same = lambda j: {k: v for k, v in j.items() if k not in ("output", "quality")}   # noqa: E731
    assert same(j43) == same(j50)
    # The quality numbers are sums of many float64 terms: numpy 2.2 and 1.26 agree to rounding.
    q43, q50 = j43["quality"], j50["quality"]
    assert q43["feet"] == q50["feet"] and q43["sign_flips"] == q50["sign_flips"]
    assert q43["euler_jumps"] == q50["euler_jumps"]
    for k in ("source", "result"):
        assert q43["foot_slide_m_s"][k] == pytest.approx(q50["foot_slide_m_s"][k], rel=1e-9, abs=1e-9)
    assert header(out43).startswith(HEADER_4X + b"403") and header(out50).startswith(HEADER_50)
    d43, d50 = dump(box, "5.0.1", out43, out50)
    assert d43["saved_by"][:2] == [4, 3] and d50["saved_by"][:2] == [5, 0]
    assert_same_actions(d43, d50)
    new = j50["action"]
    assert new in d43["actions"] and d43["armatures"]["Humanoid"] == new


def json_line(proc):
    """The JSON line of a real-binary run's stdout.  Blender 4.3 also prints its banner and
    "Read blend: ..." to stdout (C stdio, block-buffered on a pipe: they may come out after
    ours, see test_json_is_the_last_stdout_line_of_the_real_binary)."""
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert len(lines) == 1, proc.stdout
    return json.loads(lines[0])


def test_json_is_the_last_stdout_line_of_the_real_binary(box, samples):
    proc = ok(box.motion_cli("info", WALK_WAVE, "--json"))
    assert json.loads(proc.stdout.strip().splitlines()[-1])["armatures"][0]["name"] == "Humanoid"


def test_quiet_real_binary_stdout_is_only_the_json(box, samples):
    """With -q (no status prints) stdout is exactly one JSON document, as with the bpy module."""
    proc = ok(box.blender("-q", "--background", "--factory-startup", "--python-exit-code", "1",
                          "--python", MOTION_CLI, "--", "info", WALK_WAVE, "--json"))
    assert json.loads(proc.stdout)["armatures"][0]["name"] == "Humanoid"


@pytest.mark.parametrize("args,needle", [
    (["freeze", WALK_WAVE, "--bones", "Nope", "--frame", "1"], "no bone named 'Nope'"),
    (["splice", WALK_WAVE, "--upper", "NoSuchAction"], "NoSuchAction"),
    (["resample", "/tmp/no/such/file.blend", "--fps", "30"], "input file not found"),
])
def test_bad_input_through_the_real_binary_is_exit_2_and_one_error_line(box, samples, args, needle):
    out = box.out / "never.blend"
    line = one_error(box.motion_cli(*args, "-o", out))
    assert needle in line, line
    assert not out.exists() and not list(box.out.iterdir())  # no output, no temporary file left


def test_python_exit_code_makes_crashes_fail(box):
    """Why motion_cli runs use --python-exit-code 1: without it a crashing script exits 0."""
    crash = ("--python-expr", "raise RuntimeError('boom')")
    assert box.blender("--background", "--factory-startup", *crash).returncode == 0
    assert box.blender("--background", "--factory-startup", "--python-exit-code", "1", *crash).returncode == 1
    missing = box.blender("--background", "--factory-startup", "--python-exit-code", "1",
                          "--python", box.root / "no_such_script.py", "--", "info", WALK_WAVE)
    assert missing.returncode == 1


# --------------------------------------------------------------------------- c. GUI under Xvfb

# Runs inside the real Blender (GUI): Sidebar > Motion visible, armature selected; from a
# timer: screenshot, find the Resample button, click it with xdotool, wait for the new
# action, screenshot again; press Ctrl+Z (the edit is undone: the old action, rate and frame
# range are back and the new action is gone) and Ctrl+Shift+Z (redone); save a copy, quit.
# Everything is logged to status.json.
GUI_SCRIPT = r'''
import json, os, subprocess, sys, time
import bpy
import numpy as np

P = json.loads(open(sys.argv[sys.argv.index("--") + 1]).read())
OUT = P["out"]
T0 = time.monotonic()
S = {"phase": "setup", "since": T0, "log": [], "clicks": [], "tries": 0, "ok": False, "factor": P["factor"]}
MAGENTA = np.array([255, 0, 255])
GREYED = np.array([150, 40, 150])    # a greyed-out button in that theme (magenta faded over the panel)


def log(*args):
    msg = "%6.2f %s" % (time.monotonic() - T0, " ".join(map(str, args)))
    S["log"].append(msg)
    print("motion-gui:", msg, flush=True)


def goto(phase):
    log("->", phase)
    S["phase"], S["since"] = phase, time.monotonic()


def finish(ok, why):
    if S.get("done"):
        return
    S.update(ok=ok, why=why, elapsed=time.monotonic() - T0, done=True)
    log("finish", ok, why)
    with open(os.path.join(OUT, "status.json"), "w") as fh:
        json.dump(S, fh, indent=1, default=str)
    bpy.ops.wm.quit_blender()


prefs = bpy.context.preferences
prefs.view.show_splash = False
prefs.use_preferences_save = False
# Operator buttons (theme "Tool" widgets) in a colour nothing else on screen has, so the
# Resample button can be found on the screenshot whatever the UI scale, font or layout.
prefs.themes[0].user_interface.wcol_tool.inner = (1.0, 0.0, 1.0, 1.0)


def view3d():
    win = bpy.context.window_manager.windows[0]
    area = max((a for a in win.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "UI")
    return win, area, region


def window_origin():
    """Top-left of Blender's X window on the root window (xdotool), else (0, 0)."""
    proc = subprocess.run(["xdotool", "search", "--onlyvisible", "--name", "Blender", "getwindowgeometry",
                           "--shell"], capture_output=True, text=True, timeout=10)
    best = None
    for block in proc.stdout.split("WINDOW=")[1:]:
        kv = dict(line.split("=", 1) for line in block.strip().splitlines()[1:] if "=" in line)
        geom = tuple(int(kv.get(k, 0)) for k in ("X", "Y", "WIDTH", "HEIGHT"))
        if best is None or geom[2] * geom[3] > best[2] * best[3]:
            best = geom
    return (best[0], best[1]) if best else (0, 0)


def screenshot(name):
    path = os.path.join(OUT, name)
    subprocess.run(["import", "-window", "root", path], check=True, timeout=20)
    ppm = subprocess.run(["convert", path, "-depth", "8", "ppm:-"], check=True, capture_output=True,
                         timeout=20).stdout
    magic, w, h, maxval, pixels = ppm.split(maxsplit=4)
    assert magic == b"P6" and maxval == b"255", magic
    img = np.frombuffer(pixels[: int(w) * int(h) * 3], np.uint8).reshape(int(h), int(w), 3)
    log("screenshot", path, img.shape)
    return img


def region_rect(win, region):
    """(left, top, right, bottom) of a region in root-window pixels (Blender's y is bottom-up)."""
    ox, oy = window_origin()
    left = ox + region.x
    top = oy + win.height - (region.y + region.height)
    return left, top, left + region.width, top + region.height


def find_button(img, rect, colour=MAGENTA, tolerance=24):
    """Centre of the topmost magenta (operator button; GREYED: a greyed one) blob inside rect, or None."""
    l, t, r, b = rect
    crop = img[t:b, l:r].astype(int)
    mask = (np.abs(crop - colour) <= tolerance).all(axis=2)
    rows = np.flatnonzero(mask.sum(axis=1) >= 20)
    if not len(rows):
        return None
    first = rows[: 1 + int(np.argmax(np.append(np.diff(rows) > 1, True)))]  # first run of adjacent rows
    cols = np.flatnonzero(mask[first].any(axis=0))
    box = [int(l + cols[0]), int(t + first[0]), int(l + cols[-1]), int(t + first[-1])]
    log("button box", box)
    if box[3] - box[1] < 8 or box[2] - box[0] < 40:
        return None
    return (box[0] + box[2]) // 2, (box[1] + box[3]) // 2, box


def layout_estimate(rect):
    """Where the Resample button would be from the panel layout as of writing (first panel's
    header, then 6 rows of ~25 px x UI scale).  Only logged, and used if the colour search
    finds nothing (then the test fails anyway): panel edits move the button."""
    s = prefs.system.ui_scale
    l, t, r, b = rect
    return int(l + (r - l - 22 * s) / 2), int(t + (44 + 6 * 25) * s)


def scene_state(ob):
    scene = bpy.context.scene
    return {"action": ob.animation_data.action.name, "fps": scene.render.fps / scene.render.fps_base,
            "frames": [scene.frame_start, scene.frame_end], "actions": sorted(a.name for a in bpy.data.actions)}


KEYS = []      # the xdotool processes sending keys: what they send is on screen only once they ended


def press(*keys):
    """Keys to the window under the pointer (no window manager: focus follows the pointer), in order."""
    log("keys", *keys)
    KEYS.append(subprocess.Popen(["xdotool", "key", "--clearmodifiers", *keys]))


def type_text(text):
    log("type", text)
    KEYS.append(subprocess.Popen(["xdotool", "type", "--delay", "60", text]))


def limit(seconds):
    """A wait's limit: ``seconds`` on an idle machine times the host's time factor (P["factor"])."""
    return seconds * P["factor"]


def running(idname):
    """Whether operator ``idname`` runs modal in the window (an edit between its steps)."""
    win = bpy.context.window_manager.windows[0]
    return any(op.bl_idname == idname for op in win.modal_operators)


IMAGES = {}    # screenshots kept between ticks (not in S: status.json stays small)


def grab(key):
    IMAGES[key] = screenshot("poll.png")
    return IMAGES[key]


def near_pointer(img):
    """The part of a screenshot where menus, searches and dialogs open: around the pointer (S["pointer"],
    set when it was moved there), away from the status bar whose reports come and go."""
    x, y = S.get("pointer", (img.shape[1] // 2, img.shape[0] // 2))
    return img[max(0, y - 400): y + 400, max(0, x - 350): x + 450]


def settled(baseline, what):
    # True once the keys sent have arrived and the screen near the pointer differs from
    # IMAGES[baseline] (taken before they were sent) in over 500 pixels and has stopped changing
    # (under 50 pixels since the last poll): what the keys opened is drawn. Fails the run after
    # limit(30) s.
    if any(k.poll() is None for k in KEYS):
        return False
    prev = IMAGES.get("poll")
    img = grab("poll")
    moved = lambda a, b: int((np.abs(near_pointer(a).astype(int) - near_pointer(b).astype(int)) > 40)  # noqa: E731
                             .any(axis=2).sum())
    changed, still = moved(img, IMAGES[baseline]), prev is not None and moved(img, prev) < 50
    if changed > 500 and still:
        log(what, "on screen:", changed, "pixels changed")
        return True
    if time.monotonic() - S["since"] > limit(30):
        finish(False, f"{what} did not appear on screen ({changed} pixels changed)")
    return False


def tick():
    if S.get("done"):
        return None
    try:
        return step()
    except Exception as exc:  # noqa: BLE001 - report and quit instead of hanging
        import traceback
        log("exception", traceback.format_exc())
        finish(False, f"exception: {exc!r}")
        return None


def step():
    now = time.monotonic()
    if now - T0 > P["timeout"]:
        finish(False, "timeout in phase " + S["phase"])
        return None
    win, area, region = view3d()
    ob = bpy.data.objects[P["armature"]]
    phase, waited = S["phase"], now - S["since"]
    if phase == "setup":
        area.spaces.active.show_region_ui = True
        layer = win.view_layer
        for o in layer.objects:
            o.select_set(o == ob)
        layer.objects.active = ob
        S["action"] = ob.animation_data.action.name
        S["before"] = scene_state(ob)
        try:
            region.active_panel_category = "Motion"  # read-only until the sidebar has been drawn once
        except (TypeError, AttributeError) as exc:
            log("category not settable yet:", exc)
        area.tag_redraw()
        if region.active_panel_category == "Motion" and region.width > 1 and bpy.context.mode == "OBJECT":
            log("sidebar", "area", area.x, area.y, area.width, area.height, "region", region.x, region.y,
                region.width, region.height, "window", win.width, win.height, "scale", prefs.system.ui_scale)
            goto("settle")
    elif phase == "settle" and waited > 1.0:
        goto("shot")
    elif phase == "shot":
        img = screenshot("before_click.png")
        rect = region_rect(win, region)
        S["region_rect"], S["estimate"] = rect, layout_estimate(rect)
        found = find_button(img, rect)
        S["tries"] += 1
        S.setdefault("search_since", now)
        if found is None and now - S["search_since"] < limit(30):
            log("no button on the screenshot yet")
            goto("settle")
            return 0.5
        if found is None:
            x, y = S["estimate"]
            S["how"] = "layout estimate"
        else:
            x, y, S["button_box"] = found
            S["how"] = "screenshot colour search"
        log("click", x, y, S["how"], "estimate", S["estimate"])
        S["clicks"].append([x, y])
        subprocess.Popen(["xdotool", "mousemove", str(x), str(y), "sleep", "0.3", "click", "1"])
        goto("clicked")
    elif phase == "clicked":
        name = ob.animation_data.action.name
        if running("MOTION_OT_resample"):
            pass                # the edit runs its steps: a click again would start a second one
        elif name != S["action"]:
            log("action is now", name)
            S["new_action"] = name
            goto("after")
        elif waited > limit(10):
            if len(S["clicks"]) < 3:
                goto("shot")
            else:
                finish(False, "clicking did not run the operator")
                return None
    elif phase == "after" and waited > 1.0:
        scene = bpy.context.scene
        S["scene"] = [scene.render.fps / scene.render.fps_base, scene.frame_start, scene.frame_end]
        S["after"] = scene_state(ob)
        screenshot("after_click.png")
        press("ctrl+z")
        goto("undoing")
    elif phase == "undoing":
        if ob.animation_data.action.name == S["action"]:
            S["undone"] = scene_state(ob)
            press("ctrl+shift+z")
            goto("redoing")
        elif waited > limit(30):
            finish(False, "Ctrl+Z did not undo the edit: " + json.dumps(scene_state(ob)))
            return None
    elif phase == "redoing":
        if ob.animation_data.action.name == S["new_action"]:
            S["redone"] = scene_state(ob)
            bpy.ops.wm.save_as_mainfile(filepath=P["saved"], copy=True)
            finish(True, "saved")
            return None
        if waited > limit(30):
            finish(False, "Ctrl+Shift+Z did not redo the edit: " + json.dumps(scene_state(ob)))
            return None
    return 0.25


bpy.app.timers.register(tick, first_interval=0.5)
'''


def run_gui(box, blend, timeout=GUI_TIMEOUT):
    """One GUI run of GUI_SCRIPT on blend; returns (status dict, stdout+stderr)."""
    script = box.root / "gui_script.py"
    script.write_text(GUI_SCRIPT)
    params = box.root / "gui_params.json"
    saved = box.out / "after_gui.blend"
    factor = time_factor()      # the machine's load as the run starts
    params.write_text(json.dumps({"out": str(box.out), "saved": str(saved), "armature": "Humanoid",
                                  "timeout": limit(timeout - 20, factor), "factor": factor, "module": MODULE}))
    w, h = GUI_SCREEN
    proc = run(["bash", CHROOT_SH, "run", "--", "xvfb-run", "-a", "-s", f"-screen 0 {w}x{h}x24",
                "blender", blend, "--python-exit-code", "1", "--python", script, "--", params],
               box.env, timeout=timeout)
    status_file = box.out / "status.json"
    log = proc.stdout + proc.stderr
    assert status_file.is_file(), f"exit {proc.returncode}, no status.json\n{log[-4000:]}"
    return json.loads(status_file.read_text()), log


def keep_artifacts(box, tmp_path, prefix):
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    kept = []
    for name in ("before_click.png", "after_click.png", "status.json"):
        src = box.out / name
        if src.is_file():
            for dst_dir in (ARTIFACTS, tmp_path):
                shutil.copy2(src, dst_dir / f"{prefix}_{name}")
            kept.append(ARTIFACTS / f"{prefix}_{name}")
    return kept


def test_gui_sidebar_resample_button_click(box, ext_zip, samples, tmp_path):
    install(box, ext_zip)
    t0 = time.monotonic()
    status, log = run_gui(box, WALK_WAVE)
    elapsed = time.monotonic() - t0
    kept = keep_artifacts(box, tmp_path, "gui_resample")
    print(f"GUI run {elapsed:.1f} s (time factor {status['factor']:.2f}); artifacts: {[str(p) for p in kept]}")
    print("\n".join(status["log"]))
    assert status["ok"], f"{status['why']}\n" + "\n".join(status["log"]) + "\n" + log[-3000:]
    # The operator ran to the end: no Python error (a failing operator can still leave its new action
    # assigned, see the after-click screenshot) and the scene is at the new rate.
    assert "Traceback" not in log, log[-5000:]
    assert status["scene"] == [30, 1, 67], status
    assert status["how"] == "screenshot colour search", status
    left, top, right, bottom = status["region_rect"]
    x, y = status["clicks"][-1]
    assert left <= x < right and top <= y < bottom, status
    assert status["new_action"] == "Walk_30fps"
    # Undo in the real GUI puts everything back (the new action is gone); redo brings the edit back.
    before, after, undone, redone = (status[k] for k in ("before", "after", "undone", "redone"))
    assert before["action"] == "Walk" and before["fps"] == 120 and "Walk_30fps" not in before["actions"]
    assert after["fps"] == 30 and after["frames"] == [1, 67] and "Walk_30fps" in after["actions"]
    assert undone == before, (undone, before)
    assert redone == after, (redone, after)
    assert elapsed < limit(GUI_TIMEOUT, status["factor"])
    (saved,) = dump(box, "5.0.1", box.out / "after_gui.blend")
    assert saved["saved_by"][:2] == [4, 3]
    assert saved["armatures"] == {"Humanoid": "Walk_30fps"}
    assert {"Walk", "Wave", "Walk_30fps"} <= set(saved["actions"])
    assert saved["fps"] == 30 and saved["frames"] == [1, 67]
    walk30 = saved["actions"]["Walk_30fps"]["curves"]
    assert all(len(c["co"]) == 2 * 67 for c in walk30.values())


# The menu and F3 open a dialog prefilled from the sidebar; each panel is photographed.
# Runs the helpers of GUI_SCRIPT (up to its step machine) with its own steps: screenshots of
# the sidebar in Object, Pose and Edit Mode (and with the Options sub-panels open), then F3
# "Splice Upper Body" -> dialog (Upper picked in the panel, Weight 0.5 from the panel) ->
# Return; then the Motion Toolkit menu -> "Resample..." -> dialog (the panel says Speed x2)
# -> Return; then the same dialog -> Return and Escape at once (the edit is cancelled between
# its steps); the operators' properties are logged to status.json.
GUI_DIALOG_STEPS = r"""
SHOTS = []


def sidebar_shot(name):
    win, area, region = view3d()
    img = screenshot(name + "_full.png")
    l, t, r, b = region_rect(win, region)
    subprocess.run(["convert", os.path.join(OUT, name + "_full.png"), "-crop", f"{r - l}x{b - t}+{l}+{t}",
                    "+repage", os.path.join(OUT, name + ".png")], check=True, timeout=20)
    os.remove(os.path.join(OUT, name + "_full.png"))
    SHOTS.append(name + ".png")
    return img


def override():
    win, area, region = view3d()
    main = next(r for r in area.regions if r.type == "WINDOW")
    return bpy.context.temp_override(window=win, area=area, region=main)


def mode(m):
    with override():
        bpy.ops.object.mode_set(mode=m)


def hover_viewport():
    win, area, region = view3d()
    ox, oy = window_origin()
    x = ox + area.x + area.width // 3
    y = oy + win.height - (area.y + area.height // 2)
    S["pointer"] = (x, y)
    subprocess.run(["xdotool", "mousemove", str(x), str(y)], timeout=10)


def open_edit_menu():
    hover_viewport()
    with override():
        bpy.ops.wm.call_menu(name="MOTION_MT_edit")


def edit_ran(ob, before, what, idname, then, waited):
    # Once the edit has ended and ob plays another action than ``before``: record it and the
    # operator's properties (S[what + "_action"], S[what + "_op"]) and go to ``then``. False (the
    # run failed) when nothing ran within limit(60) s.
    name = ob.animation_data.action.name
    if running(idname):
        return True
    if name != before:
        S[what + "_action"], S[what + "_op"] = name, last_op(idname)
        log(what, name, S[what + "_op"])
        goto(then)
    elif waited > limit(60):
        screenshot(what + "_failed.png")
        finish(False, f"the {what} dialog did not run the edit")
        return False
    return True


def shot_and_confirm(name, then):
    # Screenshot the dialog on screen, press Return (its OK button), go to phase ``then``.
    screenshot(name)
    press("Return")
    goto(then)


def last_op(idname):
    ops = [o for o in bpy.context.window_manager.operators if o.bl_idname == idname]
    if not ops:
        return None
    p = ops[-1].properties
    return {k: (getattr(p, k) if not hasattr(getattr(p, k), "__len__") or isinstance(getattr(p, k), str)
                else list(getattr(p, k))) for k in p.bl_rna.properties.keys() if k != "rna_type"}


def step():
    now = time.monotonic()
    if now - T0 > P["timeout"]:
        finish(False, "timeout in phase " + S["phase"])
        return None
    win, area, region = view3d()
    ob = bpy.data.objects[P["armature"]]
    phase, waited = S["phase"], now - S["since"]
    if phase == "setup":
        area.spaces.active.show_region_ui = True
        for o in win.view_layer.objects:
            o.select_set(o == ob)
        win.view_layer.objects.active = ob
        try:
            region.active_panel_category = "Motion"
        except (TypeError, AttributeError) as exc:
            log("category not settable yet:", exc)
        settings = bpy.context.scene.motion_toolkit
        settings.splice.weight = 0.5
        settings.resample.target, settings.resample.factor = "FACTOR", 2.0
        ob.motion_toolkit.splice_upper_action = bpy.data.actions["Wave"]
        S["start_action"] = ob.animation_data.action.name
        area.tag_redraw()
        if region.active_panel_category == "Motion" and region.width > 1 and bpy.context.mode == "OBJECT":
            log("sidebar region", region.x, region.y, region.width, region.height, "window", win.width, win.height)
            goto("shot_object")
    elif phase == "shot_object" and waited > 1.5:
        sidebar_shot("panels_object_mode")
        mode("POSE")
        for pb in ob.pose.bones:
            if hasattr(pb, "select"):
                pb.select = False
            else:
                pb.bone.select = False
        area.tag_redraw()
        goto("shot_pose")
    elif phase == "shot_pose" and waited > 1.0:
        sidebar_shot("panels_pose_mode_nothing_selected")
        before = screenshot("pose_sidebar.png")
        found = find_button(before, region_rect(win, region), GREYED, 30)
        if found is None:
            finish(False, "no greyed button in the sidebar in Pose Mode with no bone selected")
            return None
        x, y, box = found
        S["hover_box"], S["hover_before"] = box, before
        log("hover greyed button", x, y, box)
        subprocess.run(["xdotool", "mousemove", str(x), str(y)], timeout=10)
        goto("hover_wait")
    elif phase == "hover_wait" and waited > 1.0:
        # The tooltip opens below the pointer once it rests: the pixels there change (polled until they
        # do, up to limit(30) s). Its text (the operator's description: "Disabled: Select the bones to
        # freeze") is on the screenshot.
        after = screenshot("freeze_tooltip.png")
        l, t, r, b = S["hover_box"]
        below = (slice(b + 4, b + 90), slice(max(0, l - 40), r + 260))
        changed = (np.abs(after[below].astype(int) - S["hover_before"][below].astype(int)) > 40).any(axis=2)
        S["tooltip_pixels"] = int(changed.sum())
        log("tooltip pixels changed below the button", S["tooltip_pixels"])
        if S["tooltip_pixels"] <= 1000 and waited < limit(30):
            return 0.25
        S.pop("hover_before")
        mode("EDIT")
        area.tag_redraw()
        goto("shot_edit")
    elif phase == "shot_edit" and waited > 1.0:
        sidebar_shot("panels_edit_mode")
        mode("OBJECT")
        area.tag_redraw()
        goto("f3")
    elif phase == "f3" and waited > 1.0:
        hover_viewport()
        grab("before_f3")
        press("F3")
        goto("f3_type")
    elif phase == "f3_type" and settled("before_f3", "the F3 search"):
        IMAGES["search_empty"] = IMAGES["poll"]
        type_text("Splice Upper")
        goto("f3_pick")
    elif phase == "f3_pick" and settled("search_empty", "the search result"):
        IMAGES["search"] = screenshot("f3_search.png")
        press("Return")
        goto("splice_dialog")
    elif phase == "splice_dialog" and settled("search", "the splice dialog"):
        screenshot("splice_dialog.png")
        S["before_splice_confirm"] = ob.animation_data.action.name
        press("Return")
        goto("splice_done")
    elif phase == "splice_done":
        if not edit_ran(ob, S["start_action"], "splice", "MOTION_OT_splice_upper_body", "menu", waited):
            return None
    elif phase == "menu" and waited > 1.0:
        hover_viewport()
        grab("before_menu")
        open_edit_menu()
        goto("menu_open")
    elif phase == "menu_open" and settled("before_menu", "the menu"):
        IMAGES["menu"] = screenshot("menu.png")            # the first entry (Resample...) is under the pointer
        press("Return")
        goto("resample_dialog")
    elif phase == "resample_dialog" and settled("menu", "the resample dialog"):
        shot_and_confirm("resample_dialog.png", "resample_done")
    elif phase == "resample_done":
        if not edit_ran(ob, S["splice_action"], "resample", "MOTION_OT_resample", "esc_menu", waited):
            return None
    elif phase == "esc_menu" and waited > 1.0:
        S["actions_before_esc"] = sorted(a.name for a in bpy.data.actions)
        S["last_before_esc"] = bpy.context.scene.motion_toolkit.resample.last_result
        hover_viewport()
        grab("before_esc_menu")
        open_edit_menu()
        goto("esc_menu_open")
    elif phase == "esc_menu_open" and settled("before_esc_menu", "the menu (for Esc)"):
        grab("esc_menu")
        press("Return")
        goto("esc_dialog")
    elif phase == "esc_dialog" and settled("esc_menu", "the resample dialog (for Esc)"):
        press("Return", "Escape")       # OK, then Esc while the edit runs its steps
        goto("esc_check")
    elif phase == "esc_check":
        last = bpy.context.scene.motion_toolkit.resample.last_result
        ended = not running("MOTION_OT_resample") and (last != S["last_before_esc"]
                                                       or ob.animation_data.action.name != S["resample_action"])
        if ended or waited > limit(30):
            S["after_esc"] = {"action": ob.animation_data.action.name,
                              "actions": sorted(a.name for a in bpy.data.actions), "last_result": last}
            log("after Esc", S["after_esc"])
            goto("clean_up")
    elif phase == "clean_up" and waited > 1.0:
        # Clean Up Results from the viewport: its dialog lists what it will delete; Return deletes it.
        write = __import__(P["module"] + ".addon.blender.write", fromlist=["write"])
        S["clean_up_listed"] = [a.name for a in write.unused_results()]
        hover_viewport()
        grab("before_clean_up")
        with override():
            bpy.ops.anim.motion_clean_up_results("INVOKE_DEFAULT")
        goto("clean_up_dialog")
    elif phase == "clean_up_dialog" and settled("before_clean_up", "the Clean Up Results dialog"):
        shot_and_confirm("clean_up_dialog.png", "clean_up_done")
    elif phase == "clean_up_done":
        left = sorted(a.name for a in bpy.data.actions)
        if not set(S["clean_up_listed"]) & set(left) or waited > limit(30):
            S["after_clean_up"] = left
            log("after Clean Up Results", left)
            goto("options_open")
    elif phase == "options_open" and waited > 1.0:
        sidebar_shot("panels_after_edits")
        S["shots"] = SHOTS
        finish(True, "done")
        return None
    return 0.25


bpy.app.timers.register(tick, first_interval=0.5)
"""
GUI_DIALOG_SCREEN = (1400, 1500)
DIALOG_SHOTS = ("panels_object_mode.png", "panels_pose_mode_nothing_selected.png", "freeze_tooltip.png",
                "panels_edit_mode.png",
                "f3_search.png", "splice_dialog.png", "menu.png", "resample_dialog.png", "clean_up_dialog.png",
                "panels_after_edits.png")


def test_gui_menu_and_f3_open_dialogs_prefilled_from_the_sidebar(box, ext_zip, samples, tmp_path):
    install(box, ext_zip)
    head = GUI_SCRIPT[: GUI_SCRIPT.index("\ndef tick():")]
    tick = GUI_SCRIPT[GUI_SCRIPT.index("\ndef tick():"): GUI_SCRIPT.index("\ndef step():")]
    script = box.root / "gui_dialog_script.py"
    script.write_text(head + tick + GUI_DIALOG_STEPS)
    params = box.root / "gui_params.json"
    factor = time_factor()
    params.write_text(json.dumps({"out": str(box.out), "saved": "", "armature": "Humanoid",
                                  "timeout": limit(GUI_TIMEOUT - 20, factor), "factor": factor,
                                  "module": MODULE}))
    w, h = GUI_DIALOG_SCREEN
    proc = run(["bash", CHROOT_SH, "run", "--", "xvfb-run", "-a", "-s", f"-screen 0 {w}x{h}x24",
                "blender", WALK_WAVE, "--python-exit-code", "1", "--python", script, "--", params],
               box.env, timeout=GUI_TIMEOUT)
    log_text = proc.stdout + proc.stderr
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    for name in DIALOG_SHOTS + ("status.json", "splice_failed.png", "resample_failed.png"):
        if (box.out / name).is_file():
            shutil.copy2(box.out / name, ARTIFACTS / f"gui_dialog_{name}")
    assert (box.out / "status.json").is_file(), f"exit {proc.returncode}\n{log_text[-4000:]}"
    status = json.loads((box.out / "status.json").read_text())
    print("\n".join(status["log"]))
    assert status["ok"], f"{status['why']}\n" + "\n".join(status["log"]) + "\n" + log_text[-3000:]
    assert "Traceback" not in log_text, log_text[-5000:]
    # F3 -> Splice Upper Body: the dialog had the upper action picked in the panel and its weight.
    assert status["splice_action"] == "Walk+Wave"
    assert status["splice_op"]["upper_action"] == "Wave" and status["splice_op"]["weight"] == 0.5
    # Hovering the greyed Freeze button in Pose Mode with no bone selected opens its tooltip (a box of
    # thousands of pixels below it; gui_dialog_freeze_tooltip.png shows "Disabled: Select the bones to
    # freeze", the operator's description, which tests/ui checks through RNA).
    assert status["tooltip_pixels"] > 1000, status["tooltip_pixels"]
    # The menu's Resample...: the panel's Speed x2, not 30 fps.
    assert status["resample_op"]["target"] == "FACTOR" and status["resample_op"]["factor"] == 2.0
    assert status["resample_action"] == "Walk+Wave_x2"
    # The same dialog again, then Esc right after OK: the edit stopped between its steps, nothing changed.
    after = status["after_esc"]
    assert after["action"] == "Walk+Wave_x2" and after["actions"] == status["actions_before_esc"], after
    assert after["last_result"] == "Resample Motion cancelled: nothing was changed", after
    # Clean Up Results asked first (gui_dialog_clean_up_dialog.png lists Walk+Wave, the result the
    # resample replaced and stashed), then deleted exactly what it listed.
    assert status["clean_up_listed"] == ["Walk+Wave"], status["clean_up_listed"]
    assert status["after_clean_up"] == sorted(set(status["actions_before_esc"]) - {"Walk+Wave"}), status
    for name in DIALOG_SHOTS:
        assert (ARTIFACTS / f"gui_dialog_{name}").is_file(), name


# The sidebar after a transition, every edit panel open: the Resample panel at 30 fps (its preset menu,
# the hint naming the wave it would slow), the Last Result box with the transition's report in plain
# words, and the timeline's Cut and Blend end markers (logged).
GUI_SIDEBAR_STEPS = r"""
def step():
    now = time.monotonic()
    if now - T0 > P["timeout"]:
        finish(False, "timeout in phase " + S["phase"])
        return None
    win, area, region = view3d()
    ob = bpy.data.objects[P["armature"]]
    phase, waited = S["phase"], now - S["since"]
    if phase == "setup":
        area.spaces.active.show_region_ui = True
        for o in win.view_layer.objects:
            o.select_set(o == ob)
        win.view_layer.objects.active = ob
        try:
            region.active_panel_category = "Motion"
        except (TypeError, AttributeError) as exc:
            log("category not settable yet:", exc)
        settings = bpy.context.scene.motion_toolkit
        settings.resample.target = "FPS"
        settings.resample.fps_preset = "30"
        ob.motion_toolkit.transition_to_action = bpy.data.actions["Wave"]
        area.tag_redraw()
        if region.active_panel_category == "Motion" and region.width > 1 and bpy.context.mode == "OBJECT":
            with override():
                S["transition"] = sorted(bpy.ops.motion.transition(to_action="Wave"))
            goto("shot")
    elif phase == "shot" and waited > 1.5:
        mt = bpy.context.scene.motion_toolkit
        S["last_result"], S["last_action"] = mt.last_result, mt.last_action
        S["markers"] = sorted((m.name, m.frame) for m in bpy.context.scene.timeline_markers)
        S["fps_preset"] = mt.resample.fps_preset
        S["hints"] = [h.text for h in __import__(P["module"] + ".addon.blender.edits", fromlist=["x"]).edit_named(
            "resample").hints(ob, __import__(P["module"] + ".addon.core.edits.resample",
                                             fromlist=["x"]).ResampleOptions(fps=30.0))]
        sidebar_shot("sidebar_after_transition")
        S["shots"] = SHOTS
        finish(True, "done")
        return None
    return 0.25


bpy.app.timers.register(tick, first_interval=0.5)
"""


def test_gui_sidebar_after_a_transition(box, ext_zip, samples, tmp_path):
    install(box, ext_zip)
    head = GUI_SCRIPT[: GUI_SCRIPT.index("\ndef tick():")]
    tick = GUI_SCRIPT[GUI_SCRIPT.index("\ndef tick():"): GUI_SCRIPT.index("\ndef step():")]
    helpers = GUI_DIALOG_STEPS[: GUI_DIALOG_STEPS.index("\ndef step():")]
    script = box.root / "gui_sidebar_script.py"
    script.write_text(head + tick + helpers + GUI_SIDEBAR_STEPS)
    params = box.root / "gui_params.json"
    factor = time_factor()
    params.write_text(json.dumps({"out": str(box.out), "saved": "", "armature": "Humanoid",
                                  "timeout": limit(GUI_TIMEOUT - 20, factor), "factor": factor,
                                  "module": MODULE}))
    w, h = 1400, 2100        # tall enough for every panel and the Last Result box under them
    proc = run(["bash", CHROOT_SH, "run", "--", "xvfb-run", "-a", "-s", f"-screen 0 {w}x{h}x24",
                "blender", WALK_WAVE, "--python-exit-code", "1", "--python", script, "--", params],
               box.env, timeout=GUI_TIMEOUT)
    log_text = proc.stdout + proc.stderr
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    for name in ("sidebar_after_transition.png", "status.json"):
        if (box.out / name).is_file():
            shutil.copy2(box.out / name, ARTIFACTS / f"gui_sidebar_{name}")
    assert (box.out / "status.json").is_file(), f"exit {proc.returncode}\n{log_text[-4000:]}"
    status = json.loads((box.out / "status.json").read_text())
    print("\n".join(status["log"]))
    assert status["ok"], f"{status['why']}\n" + "\n".join(status["log"]) + "\n" + log_text[-3000:]
    assert "Traceback" not in log_text, log_text[-5000:]
    assert status["transition"] == ["FINISHED"]
    assert status["last_result"].startswith("Transition Walk to Wave as Walk>Wave: cut at frame "), status
    assert status["last_action"] == "Walk>Wave"
    assert [n for n, _ in status["markers"]] == ["Blend end", "Cut"], status["markers"]
    assert status["fps_preset"] == "30"
    print("hints", status["hints"], "last result", status["last_result"])
    assert (ARTIFACTS / "gui_sidebar_sidebar_after_transition.png").is_file()


# --------------------------------------------------------------------------- d. files across versions

@pytest.fixture(scope="module")
def legacy(module_box):
    """Files written by bpy 4.2.23 (legacy actions) and what 4.2 itself computes on them."""
    box = module_box
    venv_python("4.2.23")
    src = box.root / "v42"
    ok(run([venv_python("4.2.23"), REPO / "scripts" / "make_samples.py", "--out", src], box.bpy_env("4.2.23")))
    walk, jump = src / WALK_WAVE.name, src / JUMP.name
    freeze = ["--bones", "LeftArm", "--frame", "30"]
    parallel(
        lambda: ok(box.bpy_cli("4.2.23", "positions", walk, "--out", box.out / "walk42.npz")),
        lambda: ok(box.bpy_cli("4.2.23", "positions", jump, "--out", box.out / "jump42.npz")),
        lambda: ok(box.bpy_cli("4.2.23", "freeze", walk, *freeze, "-o", box.out / "freeze42.blend")))
    ok(box.bpy_cli("4.2.23", "positions", box.out / "freeze42.blend", "--out", box.out / "freeze42.npz"))
    return {"box": box, "walk": walk, "jump": jump, "freeze_args": freeze,
            "walk42": positions(box.out / "walk42.npz"), "jump42": positions(box.out / "jump42.npz"),
            "freeze42": positions(box.out / "freeze42.npz")}


def close(a, b, atol=1e-5):
    np.testing.assert_allclose(a, b, atol=atol, rtol=0)


def test_42_files_are_legacy_and_play_the_same_in_50_and_43(legacy):
    box, walk, jump = legacy["box"], legacy["walk"], legacy["jump"]
    assert header(walk).startswith(HEADER_4X + b"402") and header(jump).startswith(HEADER_4X + b"402")
    info42 = json.loads(ok(box.bpy_cli("4.2.23", "info", walk, "--json")).stdout)
    assert all(a["slots"] == [] for a in info42["actions"])  # legacy actions: no slots
    runners = {"50": lambda *a: box.bpy_cli("5.0.1", *a), "43": box.motion_cli}
    parallel(*[lambda who=who, name=name, path=path: ok(
        runners[who]("positions", path, "--out", box.out / f"{name}{who}.npz"))
        for who in runners for name, path in (("walk", walk), ("jump", jump))])
    for name in ("walk", "jump"):
        ref, joints, frames = legacy[name + "42"]
        for who in ("50", "43"):
            pos, joints2, frames2 = positions(box.out / f"{name}{who}.npz")
            assert joints2 == joints and list(frames2) == list(frames)
            close(pos, ref)
    info50 = json.loads(ok(box.bpy_cli("5.0.1", "info", walk, "--json")).stdout)
    assert {a["name"]: a["keys"] for a in info50["actions"]} == {a["name"]: a["keys"] for a in info42["actions"]}
    assert info50["armatures"][0]["slot"]  # 5.0 converted the legacy action to a slotted one


def test_50_edits_a_42_file_correctly(legacy):
    box, walk, jump = legacy["box"], legacy["walk"], legacy["jump"]
    parallel(
        lambda: ok(box.bpy_cli("5.0.1", "resample", walk, "--fps", "30", "-o", box.out / "walk30_50.blend")),
        lambda: ok(box.bpy_cli("5.0.1", "resample", jump, "--fps", "48", "-o", box.out / "jump48_50.blend")),
        lambda: ok(box.bpy_cli("5.0.1", "freeze", walk, *legacy["freeze_args"], "-o", box.out / "freeze50.blend")))
    parallel(*[lambda n=n: ok(box.bpy_cli("5.0.1", "positions", box.out / f"{n}.blend",
                                          "--out", box.out / f"{n}.npz"))
               for n in ("walk30_50", "jump48_50", "freeze50")])
    walk_ref, joints, _ = legacy["walk42"]
    pos, joints2, frames = positions(box.out / "walk30_50.npz")
    assert joints2 == joints and len(frames) == 67
    close(pos, walk_ref[::4])  # 30 fps frame k is 120 fps frame 4k
    jump_ref = legacy["jump42"][0]
    pos = positions(box.out / "jump48_50.npz")[0]
    assert len(pos) == 2 * len(jump_ref) - 1
    close(pos[::2], jump_ref)  # the Bezier keys evaluated at the source frames
    frozen42, frozen50 = legacy["freeze42"][0], positions(box.out / "freeze50.npz")[0]
    close(frozen50, frozen42)  # 5.0 freezes the 4.2 file as 4.2 does
    moved = [joints.index(j) for j in ("LeftForeArm", "LeftHand")]
    still = [i for i, j in enumerate(joints) if j not in ("LeftArm", "LeftForeArm", "LeftHand")]
    close(frozen50[:, still], walk_ref[:, still])
    assert np.abs(frozen50[:, moved] - walk_ref[:, moved]).max() > 1e-3  # the arm did change


def test_43_edits_of_a_42_file_open_in_50(legacy):
    box, walk = legacy["box"], legacy["walk"]
    r43 = box.out / "walk30_43.blend"
    ok(box.motion_cli("resample", walk, "--fps", "30", "-o", r43))
    assert header(r43).startswith(HEADER_4X + b"403")
    parallel(lambda: ok(box.motion_cli("positions", r43, "--out", box.out / "walk30_43in43.npz")),
             lambda: ok(box.bpy_cli("5.0.1", "positions", r43, "--out", box.out / "walk30_43in50.npz")))
    ref = legacy["walk42"][0][::4]
    close(positions(box.out / "walk30_43in43.npz")[0], ref)
    close(positions(box.out / "walk30_43in50.npz")[0], ref)


def test_45_file_opens_in_50_and_50_file_opens_in_45(legacy):
    box, walk = legacy["box"], legacy["walk"]
    venv_python("4.5.15")
    r45, r50 = box.out / "walk30_45.blend", box.out / "walk30_50b.blend"
    parallel(lambda: ok(box.bpy_cli("4.5.15", "resample", walk, "--fps", "30", "-o", r45)),
             lambda: ok(box.bpy_cli("5.0.1", "resample", walk, "--fps", "30", "-o", r50)))
    assert header(r45).startswith(HEADER_4X + b"405") and header(r50).startswith(HEADER_50)
    parallel(lambda: ok(box.bpy_cli("5.0.1", "positions", r45, "--out", box.out / "r45in50.npz")),
             lambda: ok(box.bpy_cli("4.5.15", "positions", r50, "--out", box.out / "r50in45.npz")))
    ref = legacy["walk42"][0][::4]
    close(positions(box.out / "r45in50.npz")[0], ref)
    close(positions(box.out / "r50in45.npz")[0], ref)


def test_50_file_is_one_clear_error_on_42_and_43(legacy):
    box, walk = legacy["box"], legacy["walk"]
    r50 = box.out / "walk_50.blend"
    ok(box.bpy_cli("5.0.1", "resample", walk, "--factor", "1", "-o", r50))
    p42, p43 = parallel(lambda: box.bpy_cli("4.2.23", "info", r50),
                        lambda: box.motion_cli("info", r50))
    for proc in (p42, p43):
        line = one_error(proc)
        assert line.startswith(f"error: cannot open {r50}"), line
