#!/usr/bin/env bash
# Measures the viewer's frame time on cloth-32 with collisions, in the real
# window under Xvfb (software rendering: Mesa's llvmpipe). Not part of CI
# (a measurement, not a test): run it by hand, it prints one line per
# second from the viewer (PHASESPACE_VIEWER_FPS) while the cloth runs.
#
# The scene: the cloth-32 benchmark (shared/scenes §1, 1 024 particles,
# 5 826 springs, symplectic Euler at dt = 1/2000 s, so 33 steps per frame
# at 60 frames per second), pinned at one top corner only so that it swings
# down into a floor at y = −1.2 m and a wall at x = −0.5 m, where it piles
# up and rests; collisions by displacement.
# Usage: tests/e2e/viewer_frame_time.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds="${1:-10}"
target="${CARGO_TARGET_DIR:-target}"
cargo build --release --features viewer --bin phasespace
work="$(mktemp -d)"
n=$((90 + RANDOM % 100))
while [ -e "/tmp/.X$n-lock" ] || [ -e "/tmp/.X11-unix/X$n" ]; do n=$((n + 1)); done
display=":$n"
cleanup() {
    [ -n "${viewer_pid:-}" ] && kill "$viewer_pid" 2>/dev/null || true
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
sleep 1
PHASESPACE_VIEWER_FPS=1 "$target/release/phasespace" view "$work/cloth32.ron" 2>"$work/fps.log" &
viewer_pid=$!
window=""
for _ in $(seq 100); do
    window="$(xdotool search --name 'phasespace viewer' 2>/dev/null | head -1 || true)"
    [ -n "$window" ] && break
    sleep 0.2
done
xdotool windowmove "$window" 0 0 windowsize "$window" 1280 800 windowfocus "$window" 2>/dev/null || true
sleep 2
xdotool mousemove 800 400
sleep 0.5
xdotool key space
sleep "$seconds"
import -window root "$work/cloth.png" || true
grep '^viewer:' "$work/fps.log" || cat "$work/fps.log"
echo "uptime: $(uptime)"
