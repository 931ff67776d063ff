"""blender_manifest.toml says what the extension does and names every kind of file it reads and
writes (Blender shows both at install; Blender's validator checks the form: tests/test_extension.py
builds with it, tests/test_real_blender.py validates with the 4.3.2 binary's)."""
import re
import tomllib

import pytest

from tests.conftest import REPO, _bpy

MANIFEST = tomllib.loads((REPO / "blender_manifest.toml").read_text())


def suffixes(text):
    return set(re.findall(r"\.[a-z0-9]+", text))


def test_the_tagline_says_motion_and_batch_in_blenders_length():
    """64 characters cannot list every edit for long: the tagline says what kind of tool this is, and
    the README (checked below) shows each edit's command."""
    tagline = MANIFEST["tagline"].lower()
    assert "motion" in tagline and "batch" in tagline and len(MANIFEST["tagline"]) <= 64


@pytest.mark.skipif(_bpy is None, reason="the edit registry needs bpy (run scripts/setup.sh)")
def test_the_readme_shows_every_edit_on_the_command_line():
    from addon.blender.edits import EDITS
    readme = (REPO / "README.md").read_text()
    assert [e.name for e in EDITS if f"addon.cli {e.name} " not in readme] == []


@pytest.mark.skipif(_bpy is None, reason="the CLI's modules need bpy (run scripts/setup.sh)")
def test_the_file_permission_names_every_kind_of_file_read_and_written():
    from addon.cli.batch import INPUT_SUFFIXES
    from addon.cli.worker import SIDECAR_SUFFIX
    files = MANIFEST["permissions"]["files"]
    read_and_written = set(INPUT_SUFFIXES) | {".npz", ".csv"} | {"." + SIDECAR_SUFFIX.rsplit(".", 1)[1]}
    assert read_and_written == {".blend", ".bvh", ".fbx", ".glb", ".gltf", ".npz", ".csv", ".json"}
    assert read_and_written <= suffixes(files), files
    assert len(files) <= 64


def test_the_network_permission_is_the_dask_scheduler_only():
    assert set(MANIFEST["permissions"]) == {"files", "network"}
    assert "--scheduler" in MANIFEST["permissions"]["network"]
