"""Test settings shared by every test.

bpy is optional: core tests run anywhere; tests that need it use the ``bpy``
fixture (skipped with a reason when the module is absent). ``../shared/mocap`` is
needed by the real-mocap tests: under CI=true its absence fails them.
"""
import os
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# No user config may be read or written by tests (set before bpy is imported).
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="motion-toolkit-user-"))
# Blender's temporary folder (its pose clipboard, copybuffer_pose.blend, lives there) private to this
# process: two test runs at once on one machine pasted each other's copied poses (Paste X-Flipped tests).
os.environ["TMPDIR"] = tempfile.mkdtemp(prefix="motion-toolkit-tmp-")

try:
    import bpy as _bpy  # noqa: E402
except ImportError:
    _bpy = None

SHARED_MOCAP = Path(os.environ.get("MOTION_TOOLKIT_MOCAP", REPO.parent / "shared" / "mocap"))


def in_ci():
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


@pytest.fixture(scope="session")
def mocap_dir():
    if not (SHARED_MOCAP / "cmu_12_01_walk.bvh").is_file():
        msg = f"real mocap not found at {SHARED_MOCAP} (set MOTION_TOOLKIT_MOCAP or check out ../shared)"
        if in_ci():
            pytest.fail(msg + "; CI must have it")
        pytest.skip(msg)
    return SHARED_MOCAP


@pytest.fixture
def bpy():
    if _bpy is None:
        pytest.skip("the bpy module is not installed in this Python (run scripts/setup.sh)")
    _bpy.ops.wm.read_factory_settings(use_empty=True)
    return _bpy


@pytest.fixture
def addon(bpy):
    """The add-on registered on a factory-fresh file, unregistered afterwards."""
    import addon as motion_addon
    _SESSION["registered"] = True
    motion_addon.register()
    yield motion_addon
    motion_addon.unregister()


# The bpy 4.2 *module* (PyPI) crashes when Python shuts down in a process that ever registered a
# PointerProperty with a Python poll or update callback, even after unregistering it (exit 139
# once every test has passed; a four-line reproducer: register a PropertyGroup with
# PointerProperty(type=Action, poll=f) on Scene, unregister it, exit). 4.3+, 4.5, 5.0 and the
# Blender binaries do not. In such a run the test process leaves with pytest's own exit status
# after the summary, without the interpreter's shutdown.
_SESSION = {"registered": False, "status": 0}


def pytest_sessionfinish(session, exitstatus):
    _SESSION["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if (_SESSION["registered"] and _bpy is not None and _bpy.app.version < (4, 3, 0)
            and not _bpy.app.binary_path):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_SESSION["status"])


@pytest.fixture
def walk(bpy, mocap_dir):
    """cmu_12_01_walk imported in metres with the scene fps updated (120 fps)."""
    from addon.blender.files import import_bvh
    return import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)


CMU_METRES = 0.056444  # CMU's scaled inches per unit
