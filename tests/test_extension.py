"""The extension as users get it: the zip of scripts/build_extension.sh, installed with
Blender's own operators and imported as ``bl_ext.user_default.motion_toolkit``.

Runs on every bpy version of the suite (the build uses the bl_pkg CLI of the bpy
module that runs the tests). ``BLENDER_USER_RESOURCES`` is a temp dir (conftest),
so installing never touches a real user's extensions.
"""
import importlib.abc
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from addon.core.edits import specs
from tests.conftest import REPO, _bpy

BUILD = REPO / "scripts" / "build_extension.sh"
PKG_ID = "motion_toolkit"
REPO_MODULE = "user_default"
MODULE = f"bl_ext.{REPO_MODULE}.{PKG_ID}"
SAMPLE = REPO / "sample_blends" / "humanoid_walk_wave.blend"
MENUS = ("VIEW3D_MT_object_animation",)      # the Pose menu shows it as its Animation submenu
# From the registry (read without bpy): every registered edit's operator and sidebar panel.
PANELS = tuple(f"VIEW3D_PT_motion_{s.name}" for s in specs())
OPERATORS = sorted(s.operator for s in specs())
FORBIDDEN_TOP = ("tests", "sample_blends", "scripts", "bench", ".ci", "docs", "dist", "out", "README.md",
                 "pyproject.toml", ".gitignore", ".git")

pytestmark = [pytest.mark.skipif(_bpy is None, reason="building uses the bpy wheel's bl_pkg CLI (run scripts/setup.sh)"),
              pytest.mark.bpy_module]


def addon_files(root):
    """What the zip must hold for a source tree: the manifest, the entry point, addon/**.py."""
    root = Path(root)
    files = {"blender_manifest.toml", "__init__.py"}
    files |= {p.relative_to(root).as_posix() for p in (root / "addon").rglob("*.py")
              if "__pycache__" not in p.parts and not any(part.startswith(".") for part in p.parts)}
    return files


def build(source_root, out_dir):
    """Run <source_root>/scripts/build_extension.sh with this test's Python; returns (proc, zip path)."""
    env = dict(os.environ, MOTION_TOOLKIT_BUILD_PYTHON=sys.executable)
    proc = subprocess.run(["bash", str(Path(source_root) / "scripts" / "build_extension.sh"), str(out_dir)],
                          capture_output=True, text=True, env=env, timeout=120)
    lines = proc.stdout.strip().splitlines()
    return proc, Path(lines[-1]) if lines else None


def zip_names(path):
    with zipfile.ZipFile(path) as zf:
        return {n for n in zf.namelist() if not n.endswith("/")}


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist") / "not-yet-there"  # the script must create it
    proc, zip_path = build(REPO, out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert zip_path == out.resolve() / f"{PKG_ID}-0.1.0.zip" and zip_path.is_file(), proc.stdout
    return zip_path, proc


def copy_source(dst):
    """A minimal copy of the checkout that build_extension.sh can build."""
    dst.mkdir()
    shutil.copy2(REPO / "blender_manifest.toml", dst)
    shutil.copy2(REPO / "__init__.py", dst)
    shutil.copytree(REPO / "addon", dst / "addon", ignore=shutil.ignore_patterns("__pycache__"))
    (dst / "scripts").mkdir()
    shutil.copy2(BUILD, dst / "scripts")
    shutil.copy2(REPO / "scripts" / "setup.sh", dst / "scripts")
    return dst


# --------------------------------------------------------------------------- build and validate

def test_build_validates_zip_and_source(built_zip):
    zip_path, proc = built_zip
    assert proc.stderr.count("Success parsing TOML") == 2, proc.stderr  # validate <zip>, validate <source>
    assert f'created: "{zip_path}"' in proc.stderr
    assert "FATAL_ERROR" not in proc.stderr


def test_zip_holds_exactly_the_addon(built_zip):
    names = zip_names(built_zip[0])
    assert names == addon_files(REPO)
    tops = {n.split("/")[0] for n in names}
    assert tops == {"blender_manifest.toml", "__init__.py", "addon"}
    assert not tops & set(FORBIDDEN_TOP)
    assert all(n.endswith(".py") for n in names - {"blender_manifest.toml"})


def test_exclude_list_is_an_allow_list(tmp_path):
    """Stray files at the root or non-.py files in the package never reach the zip."""
    src = copy_source(tmp_path / "src")
    expected = addon_files(src)
    junk = ["LICENSE", "Makefile", "README.md", "README.rst", "CHANGELOG.md", "requirements.txt", "conftest.py",
            "setup.py", "notes.txt", "tests/test_x.py", "sample_blends/a.blend", "bench/run.py", "docs/index.md",
            "htmlcov/index.html", "tools/helper.py", ".ci/job.yml", ".env", "addon/core/table.json",
            "addon/ui/icon.png", "addon/blender/scratch.blend", "addon/blender/scratch.blend1", "addon/cli.py~",
            "addon/core/__pycache__/fk.cpython-311.pyc", "addon/.mypy_cache/x.py", "old.zip"]
    for rel in junk:
        p = src / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("junk\n")
    proc, zip_path = build(src, tmp_path / "out")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert zip_names(zip_path) == expected


def test_invalid_manifest_fails_the_build(tmp_path):
    src = copy_source(tmp_path / "src")
    manifest = src / "blender_manifest.toml"
    text = manifest.read_text()
    assert 'tagline = "' in text
    manifest.write_text(text.replace('tags = ["Animation", "Rigging"]', 'tags = ["Animation", "NotATag"]'))
    proc, _ = build(src, tmp_path / "out")
    assert proc.returncode != 0
    assert "FATAL_ERROR" in proc.stderr and "NotATag" in proc.stderr, proc.stderr


# --------------------------------------------------------------------------- install, enable, run, remove

class _NoTopLevelAddon(importlib.abc.MetaPathFinder):
    """Makes ``import addon`` fail: the installed extension must only import itself relatively."""

    def find_spec(self, name, path=None, target=None):
        if name == "addon" or name.startswith("addon."):
            raise ImportError(f"absolute import of {name!r} from the installed extension")
        return None


@pytest.fixture
def no_repo_addon():
    saved = {k: sys.modules.pop(k) for k in list(sys.modules) if k == "addon" or k.startswith("addon.")}
    guard = _NoTopLevelAddon()
    sys.meta_path.insert(0, guard)
    try:
        yield
    finally:
        sys.meta_path.remove(guard)
        for k in [k for k in sys.modules if k == "addon" or k.startswith("addon.")]:
            del sys.modules[k]
        sys.modules.update(saved)


def user_repo(bpy):
    repos = bpy.context.preferences.extensions.repos
    for i, r in enumerate(repos):
        if r.module == REPO_MODULE:
            return i, r
    pytest.fail(f"no {REPO_MODULE!r} extension repository: {[r.module for r in repos]}")


def ours(fn):
    return getattr(fn, "__module__", "").startswith(MODULE)


def state(bpy):
    """Everything the extension registers (what must appear on enable and vanish on disable)."""
    import addon_utils
    return {
        "enabled": MODULE in bpy.context.preferences.addons,
        "loaded": addon_utils.check(MODULE)[1],
        "operators": sorted(dir(bpy.ops.motion)),
        "scene_settings": hasattr(bpy.types.Scene, "motion_toolkit"),
        "panels": [p for p in PANELS if hasattr(bpy.types, p)],
        "menu_entries": {m: sum(map(ours, getattr(bpy.types, m)._dyn_ui_initialize())) for m in MENUS},
    }


ON = {"enabled": True, "loaded": True, "operators": OPERATORS, "scene_settings": True, "panels": list(PANELS),
      "menu_entries": {m: 1 for m in MENUS}}
OFF = {"enabled": False, "loaded": False, "operators": [], "scene_settings": False, "panels": [],
       "menu_entries": {m: 0 for m in MENUS}}


def cli_command_registered(bpy, capfd):
    """Whether some add-on holds ``blender --command motion``: registering it again warns 'duplicate'."""
    if not hasattr(bpy.utils, "register_cli_command"):
        return None
    capfd.readouterr()
    handle = bpy.utils.register_cli_command("motion", lambda argv: 0)
    bpy.utils.unregister_cli_command(handle)
    return "duplicate" in "".join(capfd.readouterr())


def open_armature(bpy, request):
    """The sample armature with its Walk action (or a BVH import if the samples are missing)."""
    if not SAMPLE.is_file():
        mocap_dir = request.getfixturevalue("mocap_dir")
    if SAMPLE.is_file():
        bpy.ops.wm.open_mainfile(filepath=str(SAMPLE), load_ui=False)
        ob = bpy.data.objects["Humanoid"]
    else:
        bpy.ops.import_anim.bvh(filepath=str(mocap_dir / "cmu_12_01_walk.bvh"), update_scene_fps=True,
                                update_scene_duration=True)
        ob = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    view_layer = bpy.context.view_layer
    for o in view_layer.objects:
        o.select_set(o == ob)
    view_layer.objects.active = ob
    return ob


def test_install_run_disable_reenable_uninstall(bpy, built_zip, no_repo_addon, capfd, request):
    import addon_utils
    if not hasattr(bpy.ops.extensions, "package_install_files"):
        pytest.skip(f"Blender {bpy.app.version_string} has no extensions.package_install_files")
    install_props = bpy.ops.extensions.package_install_files.get_rna_type().properties.keys()
    assert {"filepath", "repo", "enable_on_install"} <= set(install_props)
    zip_path = built_zip[0]
    index, repo = user_repo(bpy)
    pkg_dir = Path(repo.directory) / PKG_ID
    assert Path(repo.directory).resolve().is_relative_to(Path(os.environ["BLENDER_USER_RESOURCES"]).resolve())
    assert state(bpy) == OFF and cli_command_registered(bpy, capfd) in (False, None)
    result = None
    try:
        assert bpy.ops.extensions.package_install_files(
            filepath=str(zip_path), repo=REPO_MODULE, enable_on_install=True) == {"FINISHED"}
        assert state(bpy) == ON
        assert cli_command_registered(bpy, capfd) in (True, None)
        module = sys.modules[MODULE]
        assert Path(module.__file__).resolve() == (pkg_dir / "__init__.py").resolve()
        assert {p.relative_to(pkg_dir).as_posix() for p in pkg_dir.rglob("*") if p.is_file()
                and "__pycache__" not in p.parts} == zip_names(zip_path)
        assert f"{MODULE}.addon.core.edits" in sys.modules and "addon" not in sys.modules

        # The operators on a real armature (opening a file keeps the preferences, so it stays enabled).
        ob = open_armature(bpy, request)
        source = ob.animation_data.action.name
        assert bpy.ops.motion.resample(fps=30) == {"FINISHED"}
        assert ob.animation_data.action.name == f"{source}_30fps"
        assert bpy.context.scene.render.fps == 30
        assert bpy.ops.motion.freeze_joints(bones=ob.pose.bones[1].name, value="frame", frame=1) == {"FINISHED"}
        if SAMPLE.is_file():
            assert bpy.ops.motion.splice_upper_body(upper_action="Wave") == {"FINISHED"}
        assert bpy.context.scene.motion_toolkit.resample.fps == 30.0

        # Disable, enable again, disable: nothing is left behind, nothing is registered twice.
        addon_utils.disable(MODULE, default_set=True)
        assert state(bpy) == OFF and cli_command_registered(bpy, capfd) in (False, None)
        assert addon_utils.enable(MODULE, default_set=True, handle_error=pytest.fail) is not None
        assert state(bpy) == ON and cli_command_registered(bpy, capfd) in (True, None)
        assert bpy.ops.motion.resample(fps=24) == {"FINISHED"}
        addon_utils.disable(MODULE, default_set=True)
        assert state(bpy) == OFF and cli_command_registered(bpy, capfd) in (False, None)
        addon_utils.enable(MODULE, default_set=True, handle_error=pytest.fail)
        assert state(bpy) == ON
    finally:
        if pkg_dir.exists():
            result = bpy.ops.extensions.package_uninstall(repo_index=index, pkg_id=PKG_ID)
    assert result == {"FINISHED"}
    assert state(bpy) == OFF and cli_command_registered(bpy, capfd) in (False, None)
    assert not pkg_dir.exists()
    assert "addon" not in sys.modules


def test_factory_reset_disables_the_installed_extension(bpy, built_zip, capfd):
    """The conftest gotcha: read_factory_settings() resets the preferences, which disables it."""
    index, repo = user_repo(bpy)
    pkg_dir = Path(repo.directory) / PKG_ID
    try:
        assert bpy.ops.extensions.package_install_files(
            filepath=str(built_zip[0]), repo=REPO_MODULE, enable_on_install=True) == {"FINISHED"}
        assert state(bpy) == ON
        bpy.ops.wm.read_factory_settings(use_empty=True)
        assert state(bpy) == OFF and cli_command_registered(bpy, capfd) in (False, None)
    finally:
        index, _ = user_repo(bpy)
        if pkg_dir.exists():
            bpy.ops.extensions.package_uninstall(repo_index=index, pkg_id=PKG_ID)
    assert not pkg_dir.exists()
