#!/usr/bin/env bash
# Create (once) a virtualenv with the pinned bpy module from PyPI, numpy and pytest.
# Usage: scripts/setup.sh [BPY_VERSION] [lint]   (prints the venv's python on the last line;
#        "lint" also installs the pinned checkers, ruff and pyright, that scripts/test.sh runs)
# Venvs live outside the checkout so fresh clones reuse them:
#   $MOTION_TOOLKIT_VENVS (default ~/.cache/motion-toolkit/venvs)/bpy-<version>
set -euo pipefail
BPY_VERSION="${1:-${MOTION_TOOLKIT_BPY:-5.0.1}}"
ROOT="${MOTION_TOOLKIT_VENVS:-$HOME/.cache/motion-toolkit/venvs}"
VENV="$ROOT/bpy-$BPY_VERSION"
PYTHON="${MOTION_TOOLKIT_PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
if [ ! -f "$VENV/.ready" ]; then
    echo "setup: creating $VENV (bpy $BPY_VERSION; the first time downloads ~400 MB)" >&2
    rm -rf "$VENV"
    mkdir -p "$ROOT"
    "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
        "bpy==$BPY_VERSION" "pytest>=8" >&2
    "$VENV/bin/python" -c "import bpy, numpy; print('setup: bpy', bpy.app.version_string, 'numpy', numpy.__version__)" >&2
    touch "$VENV/.ready"
fi
# The optional Dask extra (motion batch --scheduler and its tests): a second marker, so that venvs made
# before it existed get it too. A failed install only warns (the tests that need it skip, except in CI).
if [ ! -f "$VENV/.ready-distributed" ]; then
    echo "setup: installing the optional 'distributed' package into $VENV" >&2
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check distributed >&2 \
        || echo "setup: warning: could not install 'distributed' (batch --scheduler needs it)" >&2
    if "$VENV/bin/python" -c "import distributed" 2>/dev/null; then
        touch "$VENV/.ready-distributed"
    fi
fi
# The checkers scripts/test.sh runs (pinned): ruff (lint) and pyright (types; its npm package is fetched
# once by the pyright wrapper with the system's node). A third marker, for venvs made before them.
LINT_PINS="ruff==0.17.5 pyright==1.1.414"
if [ "${2:-}" = "lint" ] && { [ ! -f "$VENV/.ready-lint" ] || [ "$(cat "$VENV/.ready-lint")" != "$LINT_PINS" ]; }; then
    echo "setup: installing $LINT_PINS into $VENV" >&2
    # shellcheck disable=SC2086
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check $LINT_PINS >&2
    echo "$LINT_PINS" > "$VENV/.ready-lint"
fi
echo "$VENV/bin/python"
