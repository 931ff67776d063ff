#!/usr/bin/env bash
# Run the bpy tests inside the real Blender 4.3.2 binary (Debian trixie chroot: Python 3.13,
# numpy 2.x), the way the add-on runs for users. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/blender-chroot.sh setup >&2
why="$(scripts/blender-chroot.sh check)" || { echo "skipped: $why" >&2; exit 0; }
work="$(mktemp -d /tmp/mt-inblender-XXXXXX)"
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/user"
MOCAP="$(cd .. && pwd)/shared"
binds=()
[ -d "$MOCAP" ] && binds=(--bind "$MOCAP")
scripts/blender-chroot.sh run "${binds[@]}" -- env HOME="$work" TMPDIR="$work" \
    BLENDER_USER_RESOURCES="$work/user" OPENBLAS_NUM_THREADS=1 CI="${CI:-}" \
    blender --background --factory-startup --python-exit-code 1 --python tests/run_in_blender.py -- \
    -q -m "not real_blender and not bpy_module" "$@"
