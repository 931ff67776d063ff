"""Fixtures shared by the edits' tests."""
import pytest

from tests.conftest import CMU_METRES


@pytest.fixture
def two_walks(bpy, mocap_dir):
    """Two subjects' walks (CMU 12_01 and 02_01) imported at metre scale, the first active."""
    from addon.blender.files import import_bvh
    walk = import_bvh(mocap_dir / "cmu_12_01_walk.bvh", scale=CMU_METRES)
    other = import_bvh(mocap_dir / "02_01.bvh", scale=CMU_METRES, update_scene=False)
    bpy.context.view_layer.objects.active = walk
    return walk, other
