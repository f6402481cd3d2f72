#!/usr/bin/env bash
# cloth-N side by side: Taichi, Warp and our example, in alternating rounds
# (round r: for each N: taichi, warp, ours, ours on 2 threads), then the
# medians and the ratios competitor / ours. See README.md in this directory.
# Wall time is what the scene reports; CPU time (Python tools:
# time.process_time of the step loop, all threads; ours: perf task-clock of
# the process minus its compile_s) is what a loaded machine does not
# inflate. Taichi runs on 2 threads, so its wall time on an idle machine is
# at best its CPU time / 2 ("taichi cpu/2" below).
#
# Environment:
#   PYTHON        python of the venv with taichi + warp-lang (default /work/venv-ext/bin/python)
#   CLOTH_BIN     our prebuilt example binary (default: cargo build --release
#                 --example cloth into $CARGO_TARGET_DIR and use that)
#   ROUNDS        rounds (default 5)
#   SIZES         N values (default "32 64 128")
#   STEPS         steps per run (default 2000, the scene's default)
#   TAICHI_THREADS  Taichi's cpu_max_num_threads (default 2)
#   TAICHI_FORM / WARP_FORM / WARP_LAUNCH  formulations (defaults: the faster ones)
#   LOGDIR        where every run's output goes (default: a new mktemp dir)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PYTHON="${PYTHON:-/work/venv-ext/bin/python}"
ROUNDS="${ROUNDS:-5}"
SIZES="${SIZES:-32 64 128}"
STEPS="${STEPS:-2000}"
TAICHI_THREADS="${TAICHI_THREADS:-2}"
TAICHI_FORM="${TAICHI_FORM:-gather}"
WARP_FORM="${WARP_FORM:-scatter}"
WARP_LAUNCH="${WARP_LAUNCH:-recorded}"
LOGDIR="${LOGDIR:-$(mktemp -d /tmp/run_cloth.XXXXXX)}"
mkdir -p "$LOGDIR"

if [[ -z "${CLOTH_BIN:-}" ]]; then
  : "${CARGO_TARGET_DIR:?set CLOTH_BIN or CARGO_TARGET_DIR}"
  (cd "$here/../.." && cargo build --release --example cloth)
  CLOTH_BIN="$CARGO_TARGET_DIR/release/examples/cloth"
fi
echo "ours: $CLOTH_BIN; logs: $LOGDIR"

loadavg() { cut -d' ' -f1-3 /proc/loadavg; }
echo "load before: $(loadavg)" | tee "$LOGDIR/load.txt"

for r in $(seq 1 "$ROUNDS"); do
  for n in $SIZES; do
    "$PYTHON" "$here/cloth_taichi.py" --n "$n" --steps "$STEPS" \
      --form "$TAICHI_FORM" --threads "$TAICHI_THREADS" >"$LOGDIR/taichi-$n-$r.txt" 2>&1
    "$PYTHON" "$here/cloth_warp.py" --n "$n" --steps "$STEPS" \
      --form "$WARP_FORM" --launch "$WARP_LAUNCH" >"$LOGDIR/warp-$n-$r.txt" 2>&1
    # Our example prints wall ms/step; perf's task-clock gives its CPU time
    # (whole process: set-up, reported as compile_s, is subtracted below).
    perf stat -x, -e task-clock -o "$LOGDIR/ours-$n-$r.perf" \
      "$CLOTH_BIN" --n "$n" --steps "$STEPS" --integrator symplectic-euler \
      >"$LOGDIR/ours-$n-$r.txt" 2>&1
    # The same with the force evaluation on 2 threads (like Taichi's 2).
    perf stat -x, -e task-clock -o "$LOGDIR/ours2t-$n-$r.perf" \
      "$CLOTH_BIN" --n "$n" --steps "$STEPS" --integrator symplectic-euler --threads 2 \
      >"$LOGDIR/ours2t-$n-$r.txt" 2>&1
    echo "round $r N=$n done (load $(loadavg))" | tee -a "$LOGDIR/load.txt"
  done
done
echo "load after: $(loadavg)" | tee -a "$LOGDIR/load.txt"

"$PYTHON" - "$LOGDIR" "$ROUNDS" "$STEPS" $SIZES <<'EOF'
import re, statistics, sys
logdir, rounds, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
sizes = [int(s) for s in sys.argv[4:]]
REF = {32: "-5.983083281", 64: "-225.286345103", 128: "-3408.152533860"}

def kv(path):
    out = {}
    for line in open(path):
        if ":" in line:
            k, v = line.split(":", 1)
            out[k.strip()] = v.strip()
    return out

rows = []
print()
print(f"{'N':>4} {'tool':<8} {'wall ms/step':>13} {'cpu ms/step':>12} "
      f"{'min-max wall':>16}  checksum")
for n in sizes:
    med = {}
    for tool in ("taichi", "warp", "ours", "ours2t"):
        wall, cpu, sums = [], [], set()
        for r in range(1, rounds + 1):
            d = kv(f"{logdir}/{tool}-{n}-{r}.txt")
            if tool.startswith("ours"):
                w = float(d["ms/step"])
                tc = None
                for line in open(f"{logdir}/{tool}-{n}-{r}.perf"):
                    f = line.split(",")
                    if len(f) > 2 and f[2].startswith("task-clock"):
                        tc = float(f[0])  # ms
                c = (tc - 1e3 * float(d["compile_s"])) / steps
            else:
                w = float(d["ms_per_step"])
                c = float(d["cpu_ms_per_step"])
            wall.append(w)
            cpu.append(c)
            sums.add(d["checksum"])
        ok = "ok" if sums == {REF.get(n)} else f"MISMATCH {sums} vs {REF.get(n)}"
        if n not in REF:
            ok = str(sums)
        med[tool] = (statistics.median(wall), statistics.median(cpu))
        print(f"{n:>4} {tool:<8} {med[tool][0]:>13.4f} {med[tool][1]:>12.4f} "
              f"{min(wall):>7.4f}-{max(wall):<8.4f}  {ok}")
    rows.append((n, med))
print()
print("ratios competitor / ours (1 thread) (> 1: ours faster), medians")
print(f"{'N':>4} {'taichi wall':>12} {'taichi cpu':>11} {'taichi cpu/2':>13} "
      f"{'warp wall':>10} {'warp cpu':>9} {'best wall':>10} {'best cpu*':>10}"
      f" {'taichi wall/ours2t wall':>24}")
for n, med in rows:
    o = med["ours"]
    tw, tc = med["taichi"][0] / o[0], med["taichi"][1] / o[1]
    ww, wc = med["warp"][0] / o[0], med["warp"][1] / o[1]
    t2 = med["taichi"][0] / med["ours2t"][0]
    print(f"{n:>4} {tw:>12.2f} {tc:>11.2f} {tc / 2:>13.2f} {ww:>10.2f} {wc:>9.2f}"
          f" {min(tw, ww):>10.2f} {min(tc / 2, wc):>10.2f} {t2:>24.2f}")
print("* best cpu: min(taichi cpu/2, warp cpu) / ours cpu, i.e. Taichi credited"
      " with perfect 2-thread scaling")
EOF
