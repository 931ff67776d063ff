#!/usr/bin/env bash
# Every test on every supported bpy from PyPI (4.2.23 LTS, 4.5.15 LTS, 5.0.1), plus the real
# Blender 4.3.2 binary tests where the machine can make a chroot.
set -euo pipefail
cd "$(dirname "$0")/.."
MOTION_TOOLKIT_MATRIX=full exec scripts/test.sh "$@"
