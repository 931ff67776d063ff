#!/usr/bin/env bash
# Set up (once) and run the main job: every edit on the bundled samples, headless.
# Results go to ${1:-out/demo}; the samples are never modified.
set -euo pipefail
cd "$(dirname "$0")/.."
export OPENBLAS_NUM_THREADS=1
PY="$(scripts/setup.sh | tail -n 1)"
OUT="${1:-out/demo}"
mkdir -p "$OUT"
export BLENDER_USER_RESOURCES="${BLENDER_USER_RESOURCES:-$(mktemp -d)}"
motion() { "$PY" -m addon.cli "$@" 2>"$OUT/last-stderr.log" || { cat "$OUT/last-stderr.log" >&2; exit 1; }; }
S=sample_blends
echo "== info"
motion info "$S/humanoid_walk_wave.blend"
echo "== resample the 120 fps walk to 30 fps, 24 fps and 29.97 fps"
motion resample "$S/humanoid_walk_wave.blend" --action Walk --fps 30 -o "$OUT/walk_30fps.blend"
motion resample "$S/humanoid_walk_wave.blend" --action Walk --fps 24 -o "$OUT/walk_24fps.blend"
motion resample "$S/humanoid_walk_wave.blend" --action Walk --fps 30000/1001 -o "$OUT/walk_2997fps.blend"
echo "== resample the sparse Bezier jump to half speed"
motion resample "$S/keyframed_jump.blend" --factor 0.5 -o "$OUT/jump_half_speed.blend"
echo "== freeze both arms (zombie arms), straight out in the rest pose, world space"
motion freeze "$S/humanoid_walk_wave.blend" --action Walk --bones LeftArm,RightArm --rest --space world \
    -o "$OUT/walk_zombie_arms.blend"
echo "== splice the wave onto the walk from Spine1 up"
motion splice "$S/humanoid_walk_wave.blend" --lower Walk --upper Wave --time loop -o "$OUT/walk_and_wave.blend"
echo "== transition from the walk into the wave: the cut found automatically, inertialized, aligned on the ground"
motion transition "$S/humanoid_walk_wave.blend" --from Walk --to Wave -o "$OUT/walk_then_wave.blend"
echo "== blend half of the wave into the walk's upper body (the walk's timing, the legs untouched)"
motion blend "$S/humanoid_walk_wave.blend" --action Walk --with Wave --root-bone Spine1 --weight 0.5 --timing a \
    -o "$OUT/walk_half_wave.blend"
echo "== lock the walk's feet where they land (legs by IK; the contacts are listed with --json)"
motion footlock "$S/humanoid_walk_wave.blend" --action Walk -o "$OUT/walk_feet_locked.blend"
echo "== the walk as a seamless loop (range found, wrap repaired, Cycles modifiers so it plays on)"
motion loop "$S/humanoid_walk_wave.blend" --action Walk -o "$OUT/walk_loop.blend"
echo "== the wave mirrored left to right (waving with the other hand)"
motion mirror "$S/humanoid_walk_wave.blend" --action Wave -o "$OUT/wave_mirrored.blend"
echo "== joint positions of the result"
motion positions "$OUT/walk_and_wave.blend" --out "$OUT/walk_and_wave_positions.npz"
rm -f "$OUT/last-stderr.log"
echo "Results are in $OUT/"
