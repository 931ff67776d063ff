"""The time limits of the real-binary tests scale with the machine (tests/test_real_blender.py)."""
import pytest

from tests.test_real_blender import time_factor


def test_the_factor_comes_from_the_environment_or_the_load_per_core():
    assert time_factor("3") == 3.0 and time_factor(" 1.5 ") == 1.5
    assert time_factor("", load=12.0, cpus=2) == 6.0        # 6 agents' worth of load on 2 cores
    assert time_factor("", load=0.5, cpus=2) == 1.0         # never below the base limits
    assert time_factor("", load=100.0, cpus=2) == 10.0      # a stuck machine still fails, in time


@pytest.mark.parametrize("bad", ["0.5", "0", "-2", "fast", "inf", "nan"])
def test_a_bad_factor_is_one_clear_error(bad):
    with pytest.raises(ValueError, match=r"MOTION_TOOLKIT_TIME_FACTOR must be a number >= 1, got"):
        time_factor(bad)
