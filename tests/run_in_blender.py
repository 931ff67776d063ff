"""Run the test suite inside a Blender binary (its own Python, numpy and bpy):

    blender --background --factory-startup --python-exit-code 1 --python tests/run_in_blender.py -- [PYTEST ARGS]

scripts/test-in-blender.sh does this in the Debian Blender 4.3.2 chroot.
"""
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
os.chdir(REPO)

import pytest  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
# --rootdir=tests: the checkout's root is the extension's package, whatever its folder is called
# (scripts/test.sh says why).
sys.exit(int(pytest.main(["-p", "no:cacheprovider", "--rootdir=tests", *args])))
