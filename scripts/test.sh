#!/usr/bin/env bash
# Set up (once) and run every test.
#   scripts/test.sh                 bpy 5.0.1 (the default), then the fast bpy tests on 4.2 LTS
#   MOTION_TOOLKIT_MATRIX=full ...  every test on 4.2.23, 4.5.15 and 5.0.1
#   scripts/test.sh -k splice       extra arguments go to pytest (main version only)
set -euo pipefail
cd "$(dirname "$0")/.."
export OPENBLAS_NUM_THREADS=1
run_version() {
    local version="$1"; shift
    local py
    py="$(scripts/setup.sh "$version" | tail -n 1)"
    echo "== tests on bpy $version" >&2
    "$py" -m pytest -p no:cacheprovider -q "$@"
}
if [ "${MOTION_TOOLKIT_MATRIX:-}" = "full" ]; then
    for v in 5.0.1 4.5.15 4.2.23; do run_version "$v" "$@"; done
else
    run_version 5.0.1 "$@"
    # The oldest LTS too, on everything that touches bpy except the slow real-Blender and CLI runs.
    run_version 4.2.23 -m "not real_blender and not slow" "$@"
fi
