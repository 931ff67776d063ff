#!/usr/bin/env bash
# Benchmark the edits on a long mocap take against Blender's own tools (see bench/README.md).
#   bench/run.sh [--sizes 10s,1m,10m] [--skip-baselines-over N] [--repeat 3] [--json PATH] ...
#   bench/run.sh --transition [--sizes 10s,1m,10m] ...   the transition benchmark (bench_transition.py)
# Sets up (once) the pinned bpy venv via scripts/setup.sh (MOTION_TOOLKIT_BPY picks another
# version), runs numpy on one BLAS thread and keeps Blender's user config in a temporary folder.
# Prints a table per take; writes bench/results/latest.json (override with --json).
set -euo pipefail
cd "$(dirname "$0")/.."
PY="$(scripts/setup.sh | tail -n 1)"
export OPENBLAS_NUM_THREADS=1
USER_DIR="$(mktemp -d -t motion-bench-user-XXXXXX)"
trap 'rm -rf "$USER_DIR"' EXIT
export BLENDER_USER_RESOURCES="$USER_DIR"
if [ "${1:-}" = "--transition" ]; then
    shift
    "$PY" bench/bench_transition.py "$@"
else
    "$PY" bench/bench_edits.py "$@"
fi
