#!/usr/bin/env bash
# Set up (once) and run every test.
#   scripts/test.sh                 every test on bpy 5.0.1 (including the real Blender 4.3.2 tests),
#                                   the bpy tests on bpy 4.2.23 LTS, and the bpy tests inside the
#                                   real Blender 4.3.2 binary (scripts/test-in-blender.sh)
#   MOTION_TOOLKIT_MATRIX=full ...  every test on 5.0.1, 4.5.15 and 4.2.23, and inside 4.3.2
#   scripts/test.sh --fast          the fast suite only: core, adapter, UI and parser tests on bpy 5.0.1
#                                   (no subprocesses, no slow or real-Blender tests; under a minute)
#   scripts/test.sh --lint          ruff and pyright only (the full run starts with them)
#   scripts/test.sh -k splice       extra arguments go to pytest (main version only)
set -euo pipefail
cd "$(dirname "$0")/.."
export OPENBLAS_NUM_THREADS=1
START=$SECONDS
trap 'echo "== scripts/test.sh: $((SECONDS - START)) s in all" >&2' EXIT
# Lint and types first (pyproject.toml: [tool.ruff], [tool.pyright]): zero findings from both.
PYRIGHT_FINDINGS=0
lint() {
    local bin out found
    bin="$(dirname "$1")"
    echo "== ruff and pyright" >&2
    "$bin/ruff" check addon tests scripts bench
    out="$("$bin/pyright" --pythonpath "$1" addon)" || true
    found="$(printf '%s\n' "$out" | sed -n 's/^\([0-9]*\) errors\{0,1\}, \([0-9]*\) warnings\{0,1\}.*/\1 + \2/p' | tail -n 1)"
    found=$(( ${found:-999} ))
    printf '%s\n' "$out" | tail -n 1 >&2
    if [ "$found" -gt "$PYRIGHT_FINDINGS" ]; then
        printf '%s\n' "$out"
        echo "pyright: $found findings, more than the $PYRIGHT_FINDINGS allowed (scripts/test.sh)" >&2
        return 1
    fi
}
# The checkout's root holds the extension's __init__.py, so pytest takes the checkout's folder for a
# package; a folder whose name is no Python name (motion-toolkit, a CI clone) then fails every import.
# --rootdir=tests keeps the package walk inside tests/.
PYTEST=(-m pytest -p no:cacheprovider --rootdir=tests)
if [ "${1:-}" = "--lint" ]; then
    lint "$(scripts/setup.sh 5.0.1 lint | tail -n 1)"
    exit $?
fi
if [ "${1:-}" = "--fast" ]; then
    shift
    py="$(scripts/setup.sh 5.0.1 | tail -n 1)"
    echo "== fast suite on bpy 5.0.1" >&2
    "$py" "${PYTEST[@]}" -q -m "not slow and not bpy_module and not real_blender" "$@"
    exit $?
fi
run_version() {
    local version="$1"; shift
    local py
    py="$(scripts/setup.sh "$version" | tail -n 1)"
    echo "== tests on bpy $version" >&2
    "$py" "${PYTEST[@]}" -q "$@"
}
lint "$(scripts/setup.sh 5.0.1 lint | tail -n 1)"
if [ "${MOTION_TOOLKIT_MATRIX:-}" = "full" ]; then
    for v in 5.0.1 4.5.15 4.2.23; do run_version "$v" "$@"; done
else
    # 5.0.1's tests move files between versions: the 4.2 venv must exist before they run (a fresh machine).
    scripts/setup.sh 4.2.23 >/dev/null
    run_version 5.0.1 "$@"
    # The oldest LTS too, on everything but the real-Blender tests and the benchmark (5.0.1 runs those).
    run_version 4.2.23 -m "not real_blender and not bench" "$@"
fi
echo "== bpy tests inside the real Blender 4.3.2 binary" >&2
scripts/test-in-blender.sh "$@"
