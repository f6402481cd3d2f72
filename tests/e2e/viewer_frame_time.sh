#!/usr/bin/env bash
# Measures the viewer's frame time on cloth-32 with collisions, in the real
# window under Xvfb (software rendering: Mesa's llvmpipe). Not part of CI
# (a measurement, not a test): run it by hand.
#
# The scene (tests/e2e/cloth32.py): the cloth-32 benchmark (shared/scenes
# §1, 1 024 particles, 5 826 springs, symplectic Euler at dt = 1/2000 s, so
# 33 steps per frame at 60 frames per second), pinned at one top corner
# only so that it swings down into a floor at y = −1.2 m and a wall at
# x = −0.5 m, where it piles up and rests; collisions by displacement.
# Usage: tests/e2e/viewer_frame_time.sh [FRAMES [RUNS [SCENE]]]
# (default 300 frames, 3 runs, the cloth-32 scene below; SCENE=empty
# for an empty scene). Each run is one
# window measuring FRAMES frames after 30 of warm-up
# (PHASESPACE_VIEWER_BENCH, see src/viewer/timing.rs), printing one line;
# PHASESPACE_VIEWER_SPLIT=1 in the environment adds the glFinish split of
# the frame. The environment goes through to the viewer (LP_NUM_THREADS…).
set -euo pipefail
cd "$(dirname "$0")/../.."
frames="${1:-300}"
runs="${2:-3}"
scene="${3:-}"
target="${CARGO_TARGET_DIR:-target}"
# PHASESPACE_BIN: a viewer binary already built (skips the build).
if [ -z "${PHASESPACE_BIN:-}" ]; then
    cargo build --release --features viewer --bin phasespace
    PHASESPACE_BIN="$target/release/phasespace"
fi
work="$(mktemp -d)"
n=$((90 + RANDOM % 100))
while [ -e "/tmp/.X$n-lock" ] || [ -e "/tmp/.X11-unix/X$n" ]; do n=$((n + 1)); done
display=":$n"
cleanup() {
    [ -n "${xvfb_pid:-}" ] && kill "$xvfb_pid" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT

python3 tests/e2e/cloth32.py "$work/cloth32.ron"

Xvfb "$display" -screen 0 1280x800x24 -nolisten tcp >/dev/null 2>&1 &
xvfb_pid=$!
export DISPLAY="$display"
for _ in $(seq 100); do xdotool getmouselocation >/dev/null 2>&1 && break; sleep 0.1; done
[ -z "$scene" ] && scene="$work/cloth32.ron"
[ "$scene" = empty ] && scene=""
echo "before: $(uptime)"
for run in $(seq "$runs"); do
    PHASESPACE_VIEWER_BENCH="$frames" "$PHASESPACE_BIN" view ${scene:+"$scene"} 2>"$work/fps.log" || true
    grep '^viewer timing:' "$work/fps.log" || cat "$work/fps.log"
done
echo "after: $(uptime)"
