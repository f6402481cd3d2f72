#!/usr/bin/env bash
# What a user's constraint costs to compile.
#
# Builds a scratch crate (in a temporary directory, depending on this
# checkout by path) with 1 and with 20 template constraints, each used as a
# damped energy force and stepped with an explicit (symplectic Euler) and an
# implicit (backward Euler) integrator, in release and in debug. The two
# crates share one target directory, so the dependencies are built once,
# before anything is timed; each timed build then compiles the scratch crate
# alone, from scratch (its own artifacts removed, incremental off).
#
# Prints, per profile, the CPU seconds (user + system, of cargo and the
# compilers it runs) of the 1- and 20-constraint builds, then the time to
# rebuild the 20-constraint crate in release after editing one constraint,
# and last
#
#     per constraint: release X s, debug Y s
#
# where X and Y are (CPU(20) − CPU(1)) / 19.
#
# Usage: benches/compile_cost.sh [ROUNDS]   (default 1; with more, each
# figure is the median of ROUNDS builds, alternating the two crates).
# COMPILE_COST_TARGET sets the shared target directory (default
# target/compile-cost in this checkout, kept between runs).
set -euo pipefail

rounds=${1:-1}
here=$(cd "$(dirname "$0")/.." && pwd)
target=${COMPILE_COST_TARGET:-$here/target/compile-cost}
scratch=$(mktemp -d "${TMPDIR:-/tmp}/phasespace-compile-cost.XXXXXX")
trap 'rm -rf "$scratch"' EXIT
export CARGO_TARGET_DIR=$target

# One template constraint, number $1 (a bending angle with its own scale,
# so that every one is a distinct function and type), and its use.
constraint() {
    cat <<EOF
#[constraint]
fn bend_$1(a: Vec3, b: Vec3, c: Vec3, theta0: f64) -> f64 {
    let u = a - b;
    let w = c - b;
    u.cross(&w).norm().atan2(u.dot(&w)) * $2 - theta0
}

EOF
}

use_it() {
    cat <<EOF
    total += run(|s, p, t| {
        s.add_force(Bend$1::at(p, t).spring(50.0, 0.5)).map(|_| ())
    });
EOF
}

# The crate `name` with `n` constraints; `$3` (optional) is the scale of
# constraint 0, the one an edit changes.
make_crate() {
    local name=$1 n=$2 first=${3:-1.0}
    local dir=$scratch/$name
    mkdir -p "$dir/src"
    cat >"$dir/Cargo.toml" <<EOF
[package]
name = "$name"
version = "0.0.0"
edition = "2021"
publish = false

[dependencies]
phasespace = { path = "$here", default-features = false }

[workspace]
EOF
    {
        cat <<'EOF'
//! Template constraints, each a damped energy force stepped explicitly and
//! implicitly.
use phasespace::prelude::*;

/// A chain of 12 particles, the first fixed, under gravity, with the
/// forces `add` adds on consecutive triples at their rest angles;
/// 50 symplectic Euler steps then 20 backward Euler steps. Returns the
/// sum of the final coordinates.
fn run(
    add: impl Fn(&mut ParticleSystem, [usize; 3], f64) -> Result<(), SimError>,
) -> f64 {
    let mut s = ParticleSystem::new();
    for k in 0..12 {
        let x = Vec3::new(k as f64, 0.1 * (k * k % 5) as f64, 0.0);
        s.add_particle(1.0, x, Vec3::zeros()).unwrap();
    }
    s.fix(0).unwrap();
    s.add_force(Gravity::new(Vec3::new(0.0, -9.81, 0.0))).unwrap();
    for k in 0..10 {
        let p = s.positions();
        let (u, w) = (p[k] - p[k + 1], p[k + 2] - p[k + 1]);
        let rest = u.cross(&w).norm().atan2(u.dot(&w));
        add(&mut s, [k, k + 1, k + 2], rest).unwrap();
    }
    let mut explicit = SymplecticEuler::new();
    for _ in 0..50 {
        explicit.step(&mut s, 1e-3).unwrap();
    }
    let mut implicit = BackwardEuler::new();
    for _ in 0..20 {
        implicit.step(&mut s, 1e-2).unwrap();
    }
    s.positions().iter().map(|x| x.sum()).sum()
}

EOF
        for ((i = 0; i < n; i++)); do
            if ((i == 0)); then constraint "$i" "$first"; else constraint "$i" "1.$i"; fi
            cat <<EOF
impl Bend$i {
    fn at(particles: [usize; 3], theta0: f64) -> Self {
        Self { particles, theta0 }
    }
}

EOF
        done
        echo "fn main() {"
        echo "    let mut total = 0.0;"
        for ((i = 0; i < n; i++)); do use_it "$i"; done
        echo '    println!("{total:.9}");'
        echo "}"
    } >"$dir/src/main.rs"
}

make_crate cc_one 1
make_crate cc_twenty 20

# CPU seconds (user + system of cargo and its children) of one command.
cpu() {
    /usr/bin/time -o "$scratch/time" -f '%U %S %e' "$@" >/dev/null
    awk '{ printf "%.2f %.2f\n", $1 + $2, $3 }' "$scratch/time"
}

# A from-scratch build of crate `$1` in profile `$2` (release or dev).
build() {
    local dir=$scratch/$1 profile=$2
    cargo clean --manifest-path "$dir/Cargo.toml" -p "$1" --profile "$profile" -q 2>/dev/null || true
    cpu cargo build --manifest-path "$dir/Cargo.toml" --profile "$profile" -q
}

median() { sort -n | awk '{ a[NR] = $1 } END { print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2 }'; }

echo "phasespace at $(git -C "$here" rev-parse --short HEAD)$(git -C "$here" diff --quiet || echo '+changes'), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "building the dependencies (not timed) ..."
# Incremental off here too: it is part of the path dependencies'
# fingerprint, and a change would rebuild them inside a timed build.
export CARGO_INCREMENTAL=0
for profile in release dev; do
    for crate in cc_one cc_twenty; do
        cargo build --manifest-path "$scratch/$crate/Cargo.toml" --profile "$profile" -q
    done
    # The programs must run: each prints the sum of its final coordinates.
    (cd "$scratch/cc_one" && cargo run --profile "$profile" -q >/dev/null)
done

declare -A per
for profile in release dev; do
    one=() twenty=()
    for ((r = 0; r < rounds; r++)); do
        read -r c1 w1 < <(build cc_one "$profile")
        read -r c20 w20 < <(build cc_twenty "$profile")
        one+=("$c1") twenty+=("$c20")
        echo "$profile round $((r + 1)): 1 constraint ${c1} s CPU (${w1} s wall), 20 constraints ${c20} s CPU (${w20} s wall)"
    done
    m1=$(printf '%s\n' "${one[@]}" | median)
    m20=$(printf '%s\n' "${twenty[@]}" | median)
    per[$profile]=$(awk -v a="$m1" -v b="$m20" 'BEGIN { printf "%.3f", (b - a) / 19 }')
    echo "$profile: 1 constraint ${m1} s CPU, 20 constraints ${m20} s CPU (medians)"
done

# Editing one of the 20: change constraint 0's scale and rebuild (release,
# the dependencies and the crate's previous build in place).
edits=()
for ((r = 0; r < rounds; r++)); do
    make_crate cc_twenty 20 "1.0$((r + 1))"
    read -r c w < <(cpu cargo build --manifest-path "$scratch/cc_twenty/Cargo.toml" --release -q)
    edits+=("$w")
    echo "release rebuild after editing one of 20 constraints, round $((r + 1)): ${w} s wall (${c} s CPU)"
done
echo "release rebuild after editing one of 20 constraints: $(printf '%s\n' "${edits[@]}" | median) s wall (median)"
echo "load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "per constraint: release ${per[release]} s, debug ${per[dev]} s"
