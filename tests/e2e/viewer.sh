#!/usr/bin/env bash
# End-to-end test of the viewer: the real window (eframe/glow on Mesa's
# llvmpipe) under Xvfb, driven by xdotool like a user.
#
# Part 1 opens `phasespace view` on a scene with one fixed anchor, then with
# the mouse: clicks three particles into a row beside it, drags a spring
# from each particle to the next (a bridge), Ctrl-clicks the last one fixed,
# runs it with Space and takes a screenshot of the sagging bridge
# (ImageMagick `import -window root`). Part 2 opens the cloth-32 scene
# (tests/e2e/cloth32.py: 5 826 springs, drawn by the window's GL lines) and
# checks that its springs and particles are on screen.
#
# Checked through the saved scene file (the format of `phasespace run`):
# 4 particles, 3 springs, 2 fixed particles, every spring's rest length
# equal to the distance of its particles (the drag happened while paused),
# and `phasespace run` accepts the file. The screenshot goes to
# docs/viewer.png (the README's picture) when VIEWER_SHOT=1.
#
# Robust under load (a busy 2-core machine, frames of 100 ms and more):
# nothing waits a fixed time for the viewer. It waits for the window to be
# mapped and focused (xdotool --sync) and for its first frame to show the
# anchor; after every gesture it deletes the scene file, presses Ctrl+S
# and waits for the file to come back: X delivers the window's events in
# order, so the saved scene has seen the gesture. A gesture whose effect is
# missing from it (the scene unchanged) is sent again, at most twice more;
# any other state fails. Every wait has a timeout (E2E_TIMEOUT seconds,
# default 60) and fails with the viewer's log.
#
# Part 3 opens `phasespace view` with no file in an empty directory, clicks
# two particles and presses Ctrl+S: the scene must be saved there under its
# default name (viewer.ron). Part 4 opens the cloth-32 benchmark (both top
# corners pinned, no planes), right-drags its free bottom-left corner 60 px
# left and 90 px down, runs it and waits until the corner's particles have
# followed by at least half of the drag (the particle colour's bounding box
# reaches past half of it to the left and below).
#
# Skips (exit 0, with a message) when Xvfb, xdotool or ImageMagick is not
# installed, except in CI (CI=true), where it must run.
set -euo pipefail
cd "$(dirname "$0")/../.."

missing=()
for tool in Xvfb xdotool import convert compare python3; do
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
if [ -z "${PHASESPACE_BIN:-}" ]; then
    cargo build --release --features viewer --bin phasespace
    PHASESPACE_BIN="$target/release/phasespace"
fi
bin="$(realpath "$PHASESPACE_BIN")"
timeout_s="${E2E_TIMEOUT:-60}"

work="$(mktemp -d)"
stop_viewer() {
    if [ -n "${viewer_pid:-}" ]; then
        kill "$viewer_pid" 2>/dev/null || true
        wait "$viewer_pid" 2>/dev/null || true
        viewer_pid=""
    fi
}
cleanup() {
    if [ -n "${E2E_KEEP:-}" ]; then mkdir -p "$E2E_KEEP"; cp "$work"/*.png "$work"/*.log "$E2E_KEEP"/ 2>/dev/null || true; fi
    stop_viewer
    [ -n "${xvfb_pid:-}" ] && kill "$xvfb_pid" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT
fail() {
    echo "viewer e2e: FAILED: $*" >&2
    [ -f "$work/viewer.log" ] && sed 's/^/  viewer: /' "$work/viewer.log" >&2
    exit 1
}
# The clock in microseconds; "elapsed START SECONDS" prints True once more
# than SECONDS have passed since START.
now() { echo "${EPOCHREALTIME/./}"; }
t0="$(now)"
say() { echo "[$((($(now) - t0) / 1000)) ms] $*"; }
elapsed() { if (($(now) - $1 > $2 * 1000000)); then echo True; else echo False; fi; }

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
scene="$work/bridge.ron"

# A free display number, and a server that answers before going on.
n=$((90 + RANDOM % 100))
while [ -e "/tmp/.X$n-lock" ] || [ -e "/tmp/.X11-unix/X$n" ]; do n=$((n + 1)); done
display=":$n"
Xvfb "$display" -screen 0 1280x800x24 -nolisten tcp >"$work/xvfb.log" 2>&1 &
xvfb_pid=$!
export DISPLAY="$display"
start="$(now)"
until xdotool getmouselocation >/dev/null 2>&1; do
    [ "$(elapsed "$start" 20)" = True ] && { cat "$work/xvfb.log" >&2; fail "Xvfb did not start on $display"; }
    sleep 0.1
done

# Start the viewer on $1; wait until its window is mapped, placed at the
# top left, focused, and the pointer is inside it.
open_viewer() {
    "$bin" view "$1" >"$work/viewer.log" 2>&1 &
    viewer_pid=$!
    window="$(timeout "$timeout_s" xdotool search --sync --onlyvisible --name 'phasespace viewer' | head -1 || true)"
    [ -n "$window" ] || fail "no window appeared within ${timeout_s} s"
    # No window manager: move and size are plain X requests; --sync waits
    # for the server to report them done.
    timeout "$timeout_s" xdotool windowmove --sync "$window" 0 0 || true
    timeout "$timeout_s" xdotool windowfocus --sync "$window" || fail "could not focus the window"
    move_to 700 300
}

shot() { import -window root "$1"; }

# Pixels of colour $2 (hex, e.g. 282828) in the screenshot $1, right of the
# control panel: prints "count x y", (x, y) the centre of their bounding
# box (ImageMagick: a mask of the colour, its mean and its trim box).
find_colour() {
    local out count box w h x y
    out="$(convert "$1" -crop 880x800+400+0 +repage -fill black +opaque "#$2" \
        -fill white -opaque "#$2" -format "%[fx:round(mean*w*h)] %@" info:)"
    read -r count box <<<"$out"
    if [ "$count" -eq 0 ]; then echo "0 -1 -1"; return; fi
    IFS='x+' read -r w h x y <<<"$box"
    echo "$count $((400 + x + w / 2)) $((y + h / 2))"
}

# Wait until the screen shows at least $2 pixels of colour $1; prints
# "count x y" of the last screenshot.
wait_for_colour() {
    local start found
    start="$(now)"
    while true; do
        shot "$work/wait.png"
        found="$(find_colour "$work/wait.png" "$1")"
        [ "${found%% *}" -ge "$2" ] && { echo "$found"; return; }
        [ "$(elapsed "$start" "$timeout_s")" = True ] && fail "colour #$1 not on screen after ${timeout_s} s (${found%% *} pixels)"
        sleep 0.3
    done
}

# The viewer's scene as it is now: delete the file, Ctrl+S, wait for the
# file to come back whole (Ctrl+S sent again every 10 s); prints
# "particles springs fixed".
saved_state() {
    local start sent
    rm -f "$scene"
    start="$(now)"
    sent=""
    while true; do
        if [ -z "$sent" ] || [ "$(elapsed "$sent" 10)" = True ]; then
            xdotool key --clearmodifiers ctrl+s
            sent="$(now)"
        fi
        sleep 0.1
        if [ -f "$scene" ] && python3 - "$scene" >"$work/state" 2>/dev/null <<'PY'
import re, sys
text = open(sys.argv[1]).read()
if not text.rstrip().endswith(")"):
    sys.exit(1)  # still being written
print(len(re.findall(r"\bParticle\(", text)), len(re.findall(r"\bSpring\(", text)),
      len(re.findall(r"\bFixed\(", text)))
PY
        then
            cat "$work/state"
            return
        fi
        [ "$(elapsed "$start" "$timeout_s")" = True ] && fail "Ctrl+S wrote no scene within ${timeout_s} s"
    done
}

# gesture EXPECTED BEFORE COMMAND...: run the command (xdotool gestures)
# until the saved state is EXPECTED; again only while it is still BEFORE
# (the gesture did not arrive), three attempts in all.
gesture() {
    local expected="$1" before="$2" state attempt
    shift 2
    for attempt in 1 2 3; do
        "$@"
        state="$(saved_state)"
        [ "$state" = "$expected" ] && return
        [ "$state" = "$before" ] || fail "after '$*': scene '$state', expected '$expected' (particles springs fixed)"
        # Once more after a pause, in case a save sent again by saved_state
        # was still in flight when the gesture went.
        sleep 1
        state="$(saved_state)"
        [ "$state" = "$expected" ] && return
        [ "$state" = "$before" ] || fail "after '$*': scene '$state', expected '$expected' (particles springs fixed)"
        say "viewer e2e: '$*' had no effect (attempt $attempt), sending it again"
    done
    fail "'$*' had no effect in 3 attempts"
}

# Move the pointer to x y and wait until the server has it there
# (`mousemove --sync` stalls when the pointer is there already).
move_to() {
    local X Y SCREEN WINDOW k
    xdotool mousemove "$1" "$2"
    for k in $(seq 100); do
        eval "$(xdotool getmouselocation --shell)"
        [ "$X" = "$1" ] && [ "$Y" = "$2" ] && return
        sleep 0.02
    done
    fail "the pointer did not reach ($1, $2)"
}
click_at() { # x y [modifier]: press and release, the pointer still
    move_to "$1" "$2"
    sleep 0.05
    if [ -n "${3:-}" ]; then
        xdotool keydown "$3"
        sleep 0.05
        xdotool mousedown 1
        sleep 0.05
        xdotool mouseup 1
        sleep 0.05
        xdotool keyup "$3"
    else
        xdotool mousedown 1
        sleep 0.05
        xdotool mouseup 1
    fi
}
drag() { # x0 y0 x1 y1: press, move in steps, release
    move_to "$1" "$2"
    sleep 0.05
    xdotool mousedown 1
    for s in 1 2 3 4 5 6 7 8; do
        sleep 0.03
        move_to $(($1 + ($3 - $1) * s / 8)) $(($2 + ($4 - $2) * s / 8))
    done
    sleep 0.05
    xdotool mouseup 1
}

# ---- part 1: a bridge ----------------------------------------------------
open_viewer "$scene"
# The first frame is drawn when the anchor (the only dark square of the
# fixed-particle colour #282828 in the scene view) is on screen.
read -r count ax ay < <(wait_for_colour 282828 20)
say "anchor on screen at ($ax, $ay) ($count pixels)"
cp "$work/wait.png" "$work/start.png"
[ "$(saved_state)" = "1 0 1" ] || fail "the scene did not open as written: $(cat "$work/state")"

# Click three particles into a row, 110 px apart, then drag springs.
for k in 1 2 3; do
    gesture "$((k + 1)) 0 1" "$k 0 1" click_at $((ax + 110 * k)) "$ay"
done
for k in 0 1 2; do
    gesture "4 $((k + 1)) 1" "4 $k 1" drag $((ax + 110 * k)) "$ay" $((ax + 110 * (k + 1))) "$ay"
done
gesture "4 3 2" "4 3 1" click_at $((ax + 330)) "$ay" ctrl
shot "$work/built.png"
say "bridge built"

python3 - "$scene" <<'PY'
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
if sorted((min(a, b), max(a, b)) for a, b, _ in springs) != [(0, 1), (1, 2), (2, 3)]:
    errors.append("springs %s, expected 0-1, 1-2, 2-3" % [(a, b) for a, b, _ in springs])
for a, b, r in springs:
    d = math.dist(xs[a], xs[b])
    if abs(d - r) > 1e-9 * max(1, d): errors.append("spring %d-%d rest %g, distance %g" % (a, b, r, d))
if abs(xs[1][1] - xs[0][1]) > 0.02 or not xs[0][0] < xs[1][0] < xs[2][0] < xs[3][0]:
    errors.append("particles not in a row to the right of the anchor: %s" % xs)
if errors:
    print(text); sys.exit("viewer e2e: FAILED: " + "; ".join(errors))
print("  saved scene: %d particles, %d springs (0-1, 1-2, 2-3), fixed 0 and 3, rest lengths = distances" % (len(xs), len(springs)))
PY

# Run it until the bridge has sagged (the screen differs from the built
# one by more than a few hundred pixels, Space sent again if it did not),
# then ~2 s more for the README's picture; pause.
move_to $((ax + 160)) $((ay + 250))
start="$(now)"
sent=""
while true; do
    if [ -z "$sent" ] || [ "$(elapsed "$sent" 5)" = True ]; then
        [ -n "$sent" ] && say "viewer e2e: no motion yet, sending Space again"
        xdotool key --clearmodifiers space
        sent="$(now)"
    fi
    sleep 0.3
    shot "$work/running.png"
    changed="$(compare -metric AE -fuzz 10% "$work/built.png" "$work/running.png" null: 2>&1 | cut -d' ' -f1 || true)"
    [ "${changed%.*}" -gt 500 ] 2>/dev/null && break
    [ "$(elapsed "$start" "$timeout_s")" = True ] && fail "the bridge did not move within ${timeout_s} s of Space"
done
sleep 2
shot "$work/running.png"
xdotool key --clearmodifiers space
say "running: the screen changed in $changed pixels"
if [ "${VIEWER_SHOT:-}" = "1" ]; then
    mkdir -p docs
    # The window only (it sits at the top left of the screen).
    eval "$(xdotool getwindowgeometry --shell "$window")"
    convert "$work/running.png" -crop "${WIDTH}x${HEIGHT}+0+0" +repage docs/viewer.png
fi
# The saved scene runs headless too.
"$bin" run "$scene" --duration 0.1 --out "$work/out" >/dev/null
stop_viewer

# ---- part 2: cloth-32 through the GL lines ---------------------------------
python3 tests/e2e/cloth32.py "$work/cloth32.ron"
open_viewer "$work/cloth32.ron"
# 1 024 free particles as 5×5 squares of #4682DC (PARTICLE) and the grey
# of unstrained springs (#969696) between them.
read -r blue _ < <(wait_for_colour 4682DC 10000)
read -r grey _ _ < <(find_colour "$work/wait.png" 969696)
[ "$grey" -ge 5000 ] || fail "cloth-32: $grey pixels of spring grey on screen, expected thousands"
cp "$work/wait.png" "$work/cloth.png"
say "cloth-32 on screen: $blue particle pixels, $grey spring pixels"
grep -q "GL lines unavailable" "$work/viewer.log" && fail "the window drew cloth-32 without its GL lines"
stop_viewer

# ---- part 3: save from an empty scene ----------------------------------------
mkdir -p "$work/empty"
(cd "$work/empty" && exec "$bin" view) >"$work/viewer.log" 2>&1 &
viewer_pid=$!
window="$(timeout "$timeout_s" xdotool search --sync --onlyvisible --name 'phasespace viewer' | head -1 || true)"
[ -n "$window" ] || fail "no window appeared within ${timeout_s} s"
timeout "$timeout_s" xdotool windowmove --sync "$window" 0 0 || true
timeout "$timeout_s" xdotool windowfocus --sync "$window" || fail "could not focus the window"
# The first frame: the grid's lines (#E4E4E4) are on screen.
wait_for_colour E4E4E4 500 >/dev/null
scene="$work/empty/viewer.ron"
click_at 700 300
start="$(now)"
sent=""
until [ -f "$scene" ] && grep -q "Particle(" "$scene"; do
    if [ -z "$sent" ] || [ "$(elapsed "$sent" 10)" = True ]; then
        [ -n "$sent" ] && click_at 700 300
        xdotool key --clearmodifiers ctrl+s
        sent="$(now)"
    fi
    sleep 0.2
    [ "$(elapsed "$start" "$timeout_s")" = True ] && fail "Ctrl+S on a new scene saved no viewer.ron with a particle: $(ls "$work/empty"; cat "$scene" 2>/dev/null)"
done
# The next save goes to the same file (the field now shows it).
read -r count _ <<<"$(saved_state)"
gesture "$((count + 1)) 0 0" "$count 0 0" click_at 850 300
"$bin" run "$scene" --duration 0.1 --out "$work/out3" >/dev/null || fail "the saved viewer.ron does not run"
say "save from empty: viewer.ron with 2 particles"
stop_viewer

# ---- part 4: grabbing moves the cloth --------------------------------------
python3 tests/e2e/cloth32.py "$work/cloth.ron" --two-pins
open_viewer "$work/cloth.ron"
read -r _ _ _ < <(wait_for_colour 4682DC 10000)
# The bounding box of the particle colour right of the panel: its bottom
# left corner is the cloth's free bottom-left corner.
box() {
    convert "$1" -crop 880x800+400+0 +repage -fill black +opaque "#4682DC" \
        -fill white -opaque "#4682DC" -format "%@" info:
}
IFS='x+' read -r w h x y <<<"$(box "$work/wait.png")"
cx=$((400 + x + 2)); cy=$((y + h - 3))
say "cloth corner at ($cx, $cy), box ${w}x${h}"
move_to "$cx" "$cy"
sleep 0.05
xdotool mousedown 3
for s in 1 2 3 4 5 6 7 8; do
    sleep 0.03
    move_to $((cx - 60 * s / 8)) $((cy + 90 * s / 8))
done
sleep 0.2
# Not --clearmodifiers: that would release the held button too.
xdotool key space
start="$(now)"
while true; do
    sleep 0.3
    shot "$work/grab.png"
    IFS='x+' read -r w2 h2 x2 y2 <<<"$(box "$work/grab.png")"
    left=$((400 + x2)); bottom=$((y2 + h2))
    [ "$left" -le $((cx - 30)) ] && [ "$bottom" -ge $((cy + 45)) ] && break
    [ "$(elapsed "$start" "$timeout_s")" = True ] && fail "the grabbed cloth corner did not follow: particles reach x = $left (need <= $((cx - 30))), y = $bottom (need >= $((cy + 45)))"
done
xdotool mouseup 3
xdotool key --clearmodifiers space
say "grab: the cloth reaches x = $left, y = $bottom (corner was at $cx, $cy; cursor at $((cx - 60)), $((cy + 90)))"
stop_viewer
echo "viewer-e2e: 1 passed, 0 failed"
