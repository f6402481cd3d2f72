#!/usr/bin/env bash
# End-to-end test of the viewer: the real window (eframe/glow on Mesa's
# llvmpipe) under Xvfb, driven by xdotool like a user.
#
# It opens `phasespace view` on a scene with one fixed anchor, then with the
# mouse: clicks three particles into a row beside it, drags a spring from
# each particle to the next (a bridge), Ctrl-clicks the last one fixed,
# saves with Ctrl+S, runs with Space and takes a screenshot of the sagging
# bridge (ImageMagick `import -window root`).
#
# Checked through the saved scene file (the format of `phasespace run`):
# 4 particles, 3 springs, 2 fixed particles, every spring's rest length
# equal to the distance of its particles (the drag happened while paused),
# and `phasespace run` accepts the file. The screenshot goes to
# docs/viewer.png (the README's picture) when VIEWER_SHOT=1.
#
# Skips (exit 0, with a message) when Xvfb, xdotool or ImageMagick is not
# installed, except in CI (CI=true), where it must run.
set -euo pipefail
cd "$(dirname "$0")/../.."

missing=()
for tool in Xvfb xdotool import convert python3; do
    command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
if [ ${#missing[@]} -gt 0 ]; then
    if [ "${CI:-}" = "true" ]; then
        echo "viewer e2e: FAILED: missing ${missing[*]} in CI (.ci/run installs them)" >&2
        exit 1
    fi
    echo "viewer e2e: SKIPPED: ${missing[*]} not installed (apt-get install xvfb xdotool imagemagick)"
    exit 0
fi

target="${CARGO_TARGET_DIR:-target}"
cargo build --release --features viewer --bin phasespace
bin="$target/release/phasespace"

work="$(mktemp -d)"
cleanup() {
    if [ -n "${E2E_KEEP:-}" ]; then mkdir -p "$E2E_KEEP"; cp "$work"/*.png "$work"/*.log "$E2E_KEEP"/ 2>/dev/null || true; fi
    [ -n "${viewer_pid:-}" ] && kill "$viewer_pid" 2>/dev/null || true
    [ -n "${xvfb_pid:-}" ] && kill "$xvfb_pid" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT

cat >"$work/bridge.ron" <<'EOF'
Scene(
    name: "bridge",
    duration: 5.0,
    integrator: (name: "symplectic-euler", dt: 0.0005),
    elements: [
        Particle(mass: 0.1, x: (0.0, 0.0, 0.0)),
        Fixed(particle: 0),
        Plane(point: (0.0, -1.0, 0.0), normal: (0.0, 1.0, 0.0), restitution: 0.5),
        Gravity(g: (0.0, -9.81, 0.0)),
        Drag(k: 0.02),
    ],
)
EOF

# A free display number, and a server that answers before going on.
n=$((90 + RANDOM % 100))
while [ -e "/tmp/.X$n-lock" ] || [ -e "/tmp/.X11-unix/X$n" ]; do n=$((n + 1)); done
display=":$n"
Xvfb "$display" -screen 0 1280x800x24 -nolisten tcp >"$work/xvfb.log" 2>&1 &
xvfb_pid=$!
export DISPLAY="$display"
ready=""
for _ in $(seq 100); do
    if xdotool getmouselocation >/dev/null 2>&1; then ready=1; break; fi
    sleep 0.1
done
if [ -z "$ready" ]; then
    echo "viewer e2e: FAILED: Xvfb did not start on $display" >&2
    cat "$work/xvfb.log" >&2
    exit 1
fi

"$bin" view "$work/bridge.ron" >"$work/viewer.log" 2>&1 &
viewer_pid=$!
window=""
for _ in $(seq 100); do
    window="$(xdotool search --name 'phasespace viewer' 2>/dev/null | head -1 || true)"
    [ -n "$window" ] && break
    sleep 0.2
done
if [ -z "$window" ]; then
    echo "viewer e2e: FAILED: no window appeared" >&2
    cat "$work/viewer.log" >&2
    exit 1
fi
xdotool windowmove "$window" 0 0 windowsize "$window" 1280 800 windowfocus "$window" 2>/dev/null || true
sleep 3
# Enter the window before the first click, as a user's pointer would.
xdotool mousemove 700 300
sleep 0.5

# Find the anchor on screen: the only dark square of the fixed-particle
# colour (#282828) inside the scene view (right of the control panel).
shot() { import -window root "$1"; }
shot "$work/start.png"
read -r ax ay < <(convert "$work/start.png" txt:- |
    python3 -c '
import re, sys
pts = [(int(m.group(1)), int(m.group(2))) for m in
       (re.match(r"(\d+),(\d+): .*#282828", l) for l in sys.stdin) if m]
pts = [p for p in pts if p[0] > 400]
if len(pts) < 20:
    sys.exit("anchor not found on screen (%d pixels)" % len(pts))
xs = sorted(p[0] for p in pts); ys = sorted(p[1] for p in pts)
print(xs[len(xs)//2], ys[len(ys)//2])')
echo "anchor on screen at ($ax, $ay)"

# Click three particles into a row, 110 px apart, then drag springs.
for k in 1 2 3; do
    xdotool mousemove $((ax + 110 * k)) "$ay"
    sleep 0.2
    xdotool click 1
    sleep 0.5
done
drag() { # x0 y0 x1 y1: press, move in steps, release
    xdotool mousemove "$1" "$2" mousedown 1
    for s in 1 2 3 4 5 6 7 8; do
        xdotool mousemove $(($1 + ($3 - $1) * s / 8)) $(($2 + ($4 - $2) * s / 8))
        sleep 0.03
    done
    xdotool mouseup 1
    sleep 0.5
}
for k in 0 1 2; do
    drag $((ax + 110 * k)) "$ay" $((ax + 110 * (k + 1))) "$ay"
done
xdotool mousemove $((ax + 330)) "$ay" keydown ctrl click 1 keyup ctrl
sleep 0.3
xdotool key ctrl+s
sleep 0.5
shot "$work/built.png"

python3 - "$work/bridge.ron" <<'PY'
import math, re, sys
text = open(sys.argv[1]).read()
num = r"(-?[\d.]+(?:e-?\d+)?)"
xs = [tuple(map(float, m.groups())) for m in
      re.finditer(r"Particle\([^)]*x: \(%s, %s, %s\)" % (num, num, num), text)]
springs = [(int(a), int(b), float(r)) for a, b, r in
           re.findall(r"Spring\(a: (\d+), b: (\d+),[^)]*rest: Some\(%s\)" % num, text)]
fixed = re.findall(r"Fixed\(particle: (\d+)", text)
errors = []
if len(xs) != 4: errors.append("particles: %d, expected 4" % len(xs))
if len(springs) != 3: errors.append("springs: %d, expected 3" % len(springs))
if sorted(fixed) != ["0", "3"]: errors.append("fixed: %s, expected 0 and 3" % fixed)
for a, b, r in springs:
    d = math.dist(xs[a], xs[b])
    if abs(d - r) > 1e-9 * max(1, d): errors.append("spring %d-%d rest %g, distance %g" % (a, b, r, d))
if errors:
    print(text); sys.exit("viewer e2e: FAILED: " + "; ".join(errors))
print("saved scene: %d particles, %d springs, rest lengths = distances" % (len(xs), len(springs)))
PY

# Run it: the bridge sags; then the screenshot for the README.
xdotool mousemove $((ax + 160)) $((ay + 250))
sleep 0.3
xdotool key space
sleep 3
shot "$work/running.png"
xdotool key space
if [ "${VIEWER_SHOT:-}" = "1" ]; then
    mkdir -p docs
    convert "$work/running.png" -crop 1280x800+0+0 docs/viewer.png
fi
# The saved scene runs headless too.
"$bin" run "$work/bridge.ron" --duration 0.1 --out "$work/out" >/dev/null
echo "viewer-e2e: 1 passed, 0 failed"
