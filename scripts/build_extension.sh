#!/usr/bin/env bash
# Build and validate the extension zip with Blender's own extension CLI
# (bl_pkg/cli/blender_ext.py, shipped in the bpy wheel of scripts/setup.sh).
#
#   scripts/build_extension.sh [OUTDIR]      (default: dist/ in the checkout)
#
# Prints the zip's absolute path on the last line of stdout; the CLI's own
# messages go to stderr.  Exits non-zero if the build or a validation fails.
# MOTION_TOOLKIT_BPY picks the bpy version whose CLI is used (default 5.0.1);
# MOTION_TOOLKIT_BUILD_PYTHON=/path/to/python skips setup.sh (that Python must
# have the bpy module installed).
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
OUT="${1:-$REPO/dist}"
[ $# -le 1 ] || { echo "usage: scripts/build_extension.sh [OUTDIR]" >&2; exit 2; }

PY="${MOTION_TOOLKIT_BUILD_PYTHON:-}"
if [ -z "$PY" ]; then
    PY="$("$REPO/scripts/setup.sh" | tail -n 1)"
fi

# <site-packages>/bpy/<X.Y>/scripts/...: find the bpy data dir without importing bpy
# (importing it takes ~1 s and prints nothing useful here).
BPY_DATA="$("$PY" - <<'EOF'
import glob, os, sysconfig
for sp in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
    hits = sorted(glob.glob(os.path.join(sp, "bpy", "[0-9]*.[0-9]*", "scripts")))
    if hits:
        print(os.path.dirname(hits[-1]))
        break
EOF
)"
[ -n "$BPY_DATA" ] || { echo "build_extension: no bpy module data dir found for $PY" >&2; exit 1; }
CLI="$BPY_DATA/scripts/addons_core/bl_pkg/cli/blender_ext.py"
TAGS="$BPY_DATA/scripts/modules/_bpy_internal/extensions/tags.py"
for f in "$CLI" "$TAGS"; do
    [ -f "$f" ] || { echo "build_extension: missing $f" >&2; exit 1; }
done

# The CLI fails with "Error creating archive" if the output dir does not exist.
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd -P)"

ID="$(sed -n 's/^id *= *"\(.*\)"/\1/p' "$REPO/blender_manifest.toml" | head -n 1)"
VERSION="$(sed -n 's/^version *= *"\(.*\)"/\1/p' "$REPO/blender_manifest.toml" | head -n 1)"
ZIP="$OUT/$ID-$VERSION.zip"
rm -f "$ZIP"

"$PY" "$CLI" build --source-dir "$REPO" --output-dir "$OUT" --valid-tags "$TAGS" >&2
[ -f "$ZIP" ] || { echo "build_extension: the build did not create $ZIP" >&2; exit 1; }
"$PY" "$CLI" validate "$ZIP" >&2
"$PY" "$CLI" validate "$REPO" >&2
echo "$ZIP"
