#!/usr/bin/env bash
# Derivative code side by side: SymPy- and CasADi-generated C (gcc -O3
# -march=native, derivatives_bench.c) and ours (cargo bench --bench
# derivatives, criterion, thread CPU time), in one session:
#   harness run 1, cargo bench, harness run 2;
# the competitors' figure is the median over the batches of both harness
# runs, ours criterion's median estimate. Prints tool x function x variant
# in ns per evaluation and the ratios best-competitor / ours.
#
# Environment:
#   PYTHON            python of the venv with sympy + casadi (default /work/venv-ext/bin/python)
#   BUILD             where the generated C and the harness go (default /tmp/derivatives_ext)
#   REPS              batches of ~20 ms per function per harness run (default 11)
#   CARGO_TARGET_DIR  our bench's target dir (required; criterion results go there)
#   SKIP_OURS=1       harness only
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PYTHON="${PYTHON:-/work/venv-ext/bin/python}"
BUILD="${BUILD:-/tmp/derivatives_ext}"
REPS="${REPS:-11}"
mkdir -p "$BUILD"

loadavg() { cut -d' ' -f1-3 /proc/loadavg; }

if [[ ! -f "$BUILD/gen/sympy_funcs.c" || "$here/derivatives_codegen.py" -nt "$BUILD/gen/sympy_funcs.c" ]]; then
  "$PYTHON" "$here/derivatives_codegen.py" --out "$BUILD/gen"
fi
gcc -O3 -march=native -Wall -Wno-unused-function -I "$BUILD/gen" \
  "$here/derivatives_bench.c" -lm -o "$BUILD/derivatives_bench"

echo "load before: $(loadavg)"
"$BUILD/derivatives_bench" "$REPS" raw | tee "$BUILD/harness1.txt"
echo "load: $(loadavg)"
if [[ "${SKIP_OURS:-0}" != 1 ]]; then
  : "${CARGO_TARGET_DIR:?set CARGO_TARGET_DIR for our bench}"
  rm -rf "$CARGO_TARGET_DIR/criterion/derivatives"
  (cd "$here/../.." && cargo bench --bench derivatives -- '/val') | tee "$BUILD/ours.txt"
  echo "load: $(loadavg)"
fi
"$BUILD/derivatives_bench" "$REPS" raw | tee "$BUILD/harness2.txt"
echo "load after: $(loadavg)"

"$PYTHON" - "$BUILD" "${CARGO_TARGET_DIR:-}" "${SKIP_OURS:-0}" <<'EOF'
import glob, json, os, statistics, sys
build, target, skip = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
F = ["dist", "area", "dihedral"]
V = ["val", "val+grad", "val+grad+hess"]
raw = {}
for h in ("harness1.txt", "harness2.txt"):
    for line in open(os.path.join(build, h)):
        f = line.split()
        if f and f[0] == "raw":
            raw.setdefault((f[1], f[2], f[3]), []).extend(map(float, f[4:]))
med = {k: statistics.median(v) for k, v in raw.items()}
ours = {}
if not skip:
    for bj in glob.glob(os.path.join(target, "criterion", "derivatives", "**",
                                     "new", "benchmark.json"), recursive=True):
        fid = json.load(open(bj))["full_id"]          # derivatives/dist/val
        est = json.load(open(os.path.join(os.path.dirname(bj), "estimates.json")))
        _, fn, var = fid.split("/", 2)
        ours[(fn, var)] = est["median"]["point_estimate"]  # ns per iteration
print()
print(f"{'function':<9} {'variant':<14} {'sympy':>9} {'casadi':>9} {'ours':>9} "
      f"{'best/ours':>10}   (ns per evaluation, medians)")
for fn in F:
    for v in V:
        s, c = med[("sympy", fn, v)], med[("casadi", fn, v)]
        o = ours.get((fn, v))
        os_ = f"{o:9.2f}" if o else f"{'-':>9}"
        r = f"{min(s, c) / o:10.2f}" if o else f"{'-':>10}"
        print(f"{fn:<9} {v:<14} {s:9.2f} {c:9.2f} {os_} {r}")
EOF
