"""``motion --help`` and every subcommand's ``--help`` come from the registry alone: no bpy is imported.

Run in a subprocess whose ``sys.modules['bpy']`` is None (so any ``import bpy`` raises ImportError),
from the source tree, with this test's Python (numpy only is needed).
"""
import json
import subprocess
import sys

from addon.core.edits import specs
from addon.core.options import fields
from tests.conftest import REPO

SCRIPT = r'''
import contextlib, io, json, sys
sys.modules["bpy"] = None           # poisoned: importing it raises ImportError
from addon.cli import main
out = {}
for argv in [["--help"]] + [[name, "--help"] for name in sys.argv[1:]]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = main(argv)
    out[" ".join(argv)] = [status, buf.getvalue()]
print(json.dumps({"runs": out, "blender_modules": sorted(m for m in sys.modules
                                                          if m.startswith(("addon.blender", "addon.ui")))}))
'''


def test_help_of_the_cli_and_every_edit_imports_no_bpy():
    names = [s.name for s in specs()]
    proc = subprocess.run([sys.executable, "-c", SCRIPT, *names], cwd=REPO, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    runs = result["runs"]
    assert result["blender_modules"] == []
    status, text = runs["--help"]
    assert status == 0 and all(name in text for name in names)
    for spec in specs():
        status, text = runs[f"{spec.name} --help"]
        assert status == 0 and text.startswith(f"usage: motion {spec.name} "), text[:200]
        assert "-o OUT.blend" in text
        flags = [f.flag for f in fields(spec.options) if f.spec.cli is not None and not f.spec.cli.choice_flags]
        assert flags and all(flag in text for flag in flags), (spec.name, flags)
