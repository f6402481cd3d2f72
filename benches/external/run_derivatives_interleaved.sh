#!/usr/bin/env bash
# Derivative code side by side in ONE process: the C harness
# (derivatives_bench.c, gcc -O3 -march=native) built with -DWITH_OURS and
# linked with our generated code as a static library (benches/external/ffi),
# so every rep runs a ~20 ms batch of SymPy, CasADi and ours in turn, for
# every function and variant. On a VM whose speed swings between runs of
# separate programs this is the comparison to quote: the per-rep ratios
# best-competitor / ours stay within a few per cent of each other.
#
# Environment:
#   PYTHON     python of the venv with sympy + casadi (default /work/venv-ext/bin/python)
#   BUILD      where the generated C, the library and the harness go (default /tmp/derivatives_ext)
#   REPS       reps (default 11)
#   RUSTFLAGS  passed to the library's build (for example "-C target-cpu=native",
#              the counterpart of the competitors' -march=native); the library
#              is rebuilt in its own target dir per RUSTFLAGS value
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PYTHON="${PYTHON:-/work/venv-ext/bin/python}"
BUILD="${BUILD:-/tmp/derivatives_ext}"
REPS="${REPS:-11}"
mkdir -p "$BUILD"

if [[ ! -f "$BUILD/gen/sympy_funcs.c" || "$here/derivatives_codegen.py" -nt "$BUILD/gen/sympy_funcs.c" ]]; then
  "$PYTHON" "$here/derivatives_codegen.py" --out "$BUILD/gen"
fi
flags="${RUSTFLAGS:-}"
target="$BUILD/ffi-target-$(printf '%s' "$flags" | cksum | cut -d' ' -f1)"
RUSTFLAGS="$flags" CARGO_TARGET_DIR="$target" \
  cargo build --release --manifest-path "$here/ffi/Cargo.toml"
gcc -O3 -march=native -Wall -Wno-unused-function -DWITH_OURS -I "$BUILD/gen" \
  "$here/derivatives_bench.c" "$target/release/libphasespace_derivatives_ffi.a" \
  -lm -lpthread -ldl -o "$BUILD/derivatives_bench_ours"

echo "ours built with RUSTFLAGS='$flags'; load before: $(cut -d' ' -f1-3 /proc/loadavg)"
"$BUILD/derivatives_bench_ours" "$REPS" raw | tee "$BUILD/interleaved.txt"
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"

python3 - "$BUILD/interleaved.txt" <<'PY'
import statistics, sys
lines = open(sys.argv[1]).read().splitlines()
rows = [l.split() for l in lines if l.startswith("ratio ")]
print()
for l in lines:
    if l.startswith("probe median"):
        print(l, "(about 11 on this VM's quiet phase, about 5 when the core is shared)")
print(f"{'function':<9} {'variant':<14} {'best/ours median':>17} {'min':>7} {'max':>7}   (per-rep ratios, > 1: ours faster)")
for r in rows:
    x = list(map(float, r[3:]))
    print(f"{r[1]:<9} {r[2]:<14} {statistics.median(x):17.3f} {min(x):7.3f} {max(x):7.3f}")
PY
