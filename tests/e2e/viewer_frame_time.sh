#!/usr/bin/env bash
# Measures the viewer's frame time on cloth-32 with collisions, in the real
# window under Xvfb (software rendering: Mesa's llvmpipe). Not part of CI
# (a measurement, not a test): run it by hand.
#
# The scene: the cloth-32 benchmark (shared/scenes §1, 1 024 particles,
# 5 826 springs, symplectic Euler at dt = 1/2000 s, so 33 steps per frame
# at 60 frames per second), pinned at one top corner only so that it swings
# down into a floor at y = −1.2 m and a wall at x = −0.5 m, where it piles
# up and rests; collisions by displacement.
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

python3 - "$work/cloth32.ron" <<'PY'
import math, sys
n = 32; h = 1 / (n - 1); m = 1 / n**2
ks = 2000 * (16 / n) ** 2; kd = 2e-4 * ks
p = lambda i, j: i * n + j
el = [f"Particle(mass: {m!r}, x: ({j*h!r}, {-i*h!r}, 0.0))" for i in range(n) for j in range(n)]
el += ["Fixed(particle: 0)"]
def spring(a, b, r): el.append(f"Spring(a: {a}, b: {b}, ks: {ks!r}, kd: {kd!r}, rest: Some({r!r}))")
for i in range(n):
    for j in range(n - 1): spring(p(i, j), p(i, j + 1), h)
for i in range(n - 1):
    for j in range(n): spring(p(i, j), p(i + 1, j), h)
for i in range(n - 1):
    for j in range(n - 1): spring(p(i, j), p(i + 1, j + 1), h * math.sqrt(2))
for i in range(n - 1):
    for j in range(n - 1): spring(p(i, j + 1), p(i + 1, j), h * math.sqrt(2))
for i in range(n):
    for j in range(n - 2): spring(p(i, j), p(i, j + 2), 2 * h)
for i in range(n - 2):
    for j in range(n): spring(p(i, j), p(i + 2, j), 2 * h)
el += ["Plane(point: (0.0, -1.2, 0.0), normal: (0.0, 1.0, 0.0), restitution: 0.2, friction: Linear(k_f: 0.5))",
       "Plane(point: (-0.5, 0.0, 0.0), normal: (1.0, 0.0, 0.0), restitution: 0.2)",
       "Gravity(g: (0.0, -9.81, 0.0))", f"Drag(k: {m!r})"]
open(sys.argv[1], "w").write(
    'Scene(name: "cloth-32-floor", duration: 10.0,\n'
    '    integrator: (name: "symplectic-euler", dt: 0.0005, collisions: Displace),\n'
    '    elements: [\n        ' + ",\n        ".join(el) + ",\n    ],\n)\n")
PY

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
