"""cloth-N (shared/scenes/README.md §1) in Taichi: ti.cpu, float64.

Two formulations (--form):
  scatter  one kernel per step: a loop sets each particle's force to
           gravity + drag, a loop over the springs adds f_a / f_b with
           atomic adds, a loop integrates (semi-implicit Euler).
  gather   per particle, sum the forces of its springs from a CSR adjacency
           (each spring evaluated twice, no atomics), then integrate.
Each top-level loop of a Taichi kernel is a parallel task over
cpu_max_num_threads threads (--threads, default 2).

Timed: the step loop only (ti.sync() at the end). Before it, kernel
compilation and one warm-up step on the same fields, which are then reset
to the initial state (reported as compile_s).
"""

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cloth_common as cc  # noqa: E402


def extra(ap):
    ap.add_argument("--form", choices=["scatter", "gather"], default="gather")
    ap.add_argument("--threads", type=int, default=2)


def main():
    args = cc.parse_args(extra)
    import taichi as ti

    t0 = time.perf_counter()
    ti.init(arch=ti.cpu, default_fp=ti.f64, cpu_max_num_threads=args.threads,
            log_level=ti.WARN)
    sc = cc.Scene(args.n)
    npart, ns = sc.np, sc.ns
    ks, kd, dt = sc.ks, sc.kd, cc.DT
    grav = sc.mass * cc.GRAVITY
    cdrag = sc.cdrag

    x = ti.Vector.field(3, ti.f64, shape=npart)
    v = ti.Vector.field(3, ti.f64, shape=npart)
    f = ti.Vector.field(3, ti.f64, shape=npart)
    inv_m = ti.field(ti.f64, shape=npart)
    inv_m.from_numpy(sc.inv_mass)

    if args.form == "scatter":
        sa = ti.field(ti.i32, shape=ns)
        sb = ti.field(ti.i32, shape=ns)
        rest = ti.field(ti.f64, shape=ns)
        sa.from_numpy(sc.sa)
        sb.from_numpy(sc.sb)
        rest.from_numpy(sc.rest)

        @ti.kernel
        def step():
            for p in f:
                f[p] = ti.Vector([0.0, grav, 0.0]) - cdrag * v[p]
            for s in sa:
                a, b = sa[s], sb[s]
                l = x[a] - x[b]
                ldot = v[a] - v[b]
                L = l.norm()
                fa = -(ks * (L - rest[s]) + kd * ldot.dot(l) / L) * l / L
                f[a] += fa  # atomic add
                f[b] -= fa
            for p in x:
                w = inv_m[p]
                if w > 0.0:
                    v[p] += dt * f[p] * w
                    x[p] += dt * v[p]
    else:
        start_np, other_np, rest_np = sc.adjacency()
        start = ti.field(ti.i32, shape=npart + 1)
        other = ti.field(ti.i32, shape=len(other_np))
        rest = ti.field(ti.f64, shape=len(rest_np))
        start.from_numpy(start_np)
        other.from_numpy(other_np)
        rest.from_numpy(rest_np)

        @ti.kernel
        def step():
            for p in f:
                xp, vp = x[p], v[p]
                acc = ti.Vector([0.0, 0.0, 0.0])
                for k in range(start[p], start[p + 1]):
                    o = other[k]
                    l = xp - x[o]
                    ldot = vp - v[o]
                    L = l.norm()
                    acc += -(ks * (L - rest[k]) + kd * ldot.dot(l) / L) * l / L
                f[p] = acc + ti.Vector([0.0, grav, 0.0]) - cdrag * vp
            for p in x:
                w = inv_m[p]
                if w > 0.0:
                    v[p] += dt * f[p] * w
                    x[p] += dt * v[p]

    def reset():
        x.from_numpy(sc.pos0)
        v.from_numpy(sc.pos0 * 0.0)

    reset()
    step()  # compile + warm-up step
    ti.sync()
    reset()
    ti.sync()
    compile_s = time.perf_counter() - t0

    c0 = time.process_time()
    w0 = time.perf_counter()
    for _ in range(args.steps):
        step()
    ti.sync()
    wall_s = time.perf_counter() - w0
    cpu_s = time.process_time() - c0

    cc.report("taichi %s threads=%d" % (".".join(map(str, ti.__version__)), args.threads), sc, args.steps,
              compile_s, wall_s, cpu_s, x.to_numpy(), args.form)


if __name__ == "__main__":
    main()
