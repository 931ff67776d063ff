"""Run the Motion Toolkit CLI inside a Blender binary:

    blender --background --factory-startup --python scripts/motion_cli.py -- COMMAND ARGS...

(the arguments after ``--`` are the same as ``python -m addon.cli``'s).
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from addon.cli import main, script_args  # noqa: E402

sys.exit(main(script_args()))
