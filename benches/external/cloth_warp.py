"""cloth-N (shared/scenes/README.md §1) in NVIDIA Warp: device "cpu",
float64 (wp.float64 / wp.vec3d).

Two formulations (--form):
  scatter  two launches per step: a kernel over the springs adds f_a / f_b
           into a force array with wp.atomic_add / wp.atomic_sub, then a
           kernel over the particles adds gravity and drag, integrates
           (semi-implicit Euler) and clears the force for the next step.
  gather   one launch per step: a kernel over the particles sums the forces
           of its springs from a CSR adjacency (each spring evaluated twice,
           no atomics) and integrates into a second state buffer; the two
           buffers swap every step.
--launch recorded (default) replays launch objects made once with
record_cmd=True (less Python overhead per launch); --launch plain calls
wp.launch every step.

Timed: the step loop only (wp.synchronize at the end). Before it, module
compilation and one warm-up step, after which the state is reset
(reported as compile_s). Warp's CPU backend runs a launch on one thread.
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cloth_common as cc  # noqa: E402

import warp as wp  # noqa: E402

wp.config.quiet = True
wp.set_module_options({"enable_backward": False})

F64 = wp.float64
V3 = wp.vec3d


@wp.kernel
def spring_scatter(x: wp.array(dtype=V3), v: wp.array(dtype=V3),
                   sa: wp.array(dtype=wp.int32), sb: wp.array(dtype=wp.int32),
                   rest: wp.array(dtype=F64), ks: F64, kd: F64,
                   f: wp.array(dtype=V3)):
    s = wp.tid()
    a = sa[s]
    b = sb[s]
    l = x[a] - x[b]
    ldot = v[a] - v[b]
    L = wp.length(l)
    fa = -(ks * (L - rest[s]) + kd * wp.dot(ldot, l) / L) * l / L
    wp.atomic_add(f, a, fa)
    wp.atomic_sub(f, b, fa)


@wp.kernel
def integrate(x: wp.array(dtype=V3), v: wp.array(dtype=V3),
              f: wp.array(dtype=V3), inv_m: wp.array(dtype=F64),
              grav: F64, cdrag: F64, dt: F64):
    p = wp.tid()
    zero = F64(0.0)
    vp = v[p]
    force = f[p] + V3(zero, grav, zero) - cdrag * vp
    f[p] = V3(zero, zero, zero)
    w = inv_m[p]
    if w > zero:
        vn = vp + dt * force * w
        v[p] = vn
        x[p] = x[p] + dt * vn


@wp.kernel
def gather_step(x: wp.array(dtype=V3), v: wp.array(dtype=V3),
                start: wp.array(dtype=wp.int32), other: wp.array(dtype=wp.int32),
                rest: wp.array(dtype=F64), inv_m: wp.array(dtype=F64),
                ks: F64, kd: F64, grav: F64, cdrag: F64, dt: F64,
                x_out: wp.array(dtype=V3), v_out: wp.array(dtype=V3)):
    p = wp.tid()
    zero = F64(0.0)
    xp = x[p]
    vp = v[p]
    acc = V3(zero, zero, zero)
    for k in range(start[p], start[p + 1]):
        o = other[k]
        l = xp - x[o]
        ldot = vp - v[o]
        L = wp.length(l)
        acc = acc - (ks * (L - rest[k]) + kd * wp.dot(ldot, l) / L) * l / L
    force = acc + V3(zero, grav, zero) - cdrag * vp
    w = inv_m[p]
    if w > zero:
        vn = vp + dt * force * w
        v_out[p] = vn
        x_out[p] = xp + dt * vn
    else:
        v_out[p] = vp
        x_out[p] = xp


def extra(ap):
    ap.add_argument("--form", choices=["scatter", "gather"], default="scatter")
    ap.add_argument("--launch", choices=["recorded", "plain"], default="recorded")


def main():
    args = cc.parse_args(extra)
    t0 = time.perf_counter()
    wp.init()
    dev = "cpu"
    sc = cc.Scene(args.n)
    ks, kd, dt = F64(sc.ks), F64(sc.kd), F64(cc.DT)
    grav, cdrag = F64(sc.mass * cc.GRAVITY), F64(sc.cdrag)
    inv_m = wp.array(sc.inv_mass, dtype=F64, device=dev)
    xs = [wp.zeros(sc.np, dtype=V3, device=dev) for _ in range(2)]
    vs = [wp.zeros(sc.np, dtype=V3, device=dev) for _ in range(2)]
    zeros = np.zeros_like(sc.pos0)

    if args.form == "scatter":
        sa = wp.array(sc.sa, dtype=wp.int32, device=dev)
        sb = wp.array(sc.sb, dtype=wp.int32, device=dev)
        rest = wp.array(sc.rest, dtype=F64, device=dev)
        f = wp.zeros(sc.np, dtype=V3, device=dev)
        x, v = xs[0], vs[0]
        specs = [
            (spring_scatter, sc.ns, [x, v, sa, sb, rest, ks, kd, f]),
            (integrate, sc.np, [x, v, f, inv_m, grav, cdrag, dt]),
        ]
        steps_cycle = [specs]  # the same launches every step
    else:
        s_np, o_np, r_np = sc.adjacency()
        start = wp.array(s_np, dtype=wp.int32, device=dev)
        other = wp.array(o_np, dtype=wp.int32, device=dev)
        rest = wp.array(r_np, dtype=F64, device=dev)
        # step s reads buffer s % 2 and writes buffer 1 - s % 2
        steps_cycle = [
            [(gather_step, sc.np, [xs[i], vs[i], start, other, rest, inv_m, ks,
                                   kd, grav, cdrag, dt, xs[1 - i], vs[1 - i]])]
            for i in range(2)
        ]

    if args.launch == "recorded":
        cycle = [[wp.launch(k, dim=d, inputs=a, device=dev, record_cmd=True)
                  for k, d, a in step] for step in steps_cycle]

        def run(nsteps):
            for s in range(nsteps):
                for cmd in cycle[s % len(cycle)]:
                    cmd.launch()
    else:
        def run(nsteps):
            for s in range(nsteps):
                for k, d, a in steps_cycle[s % len(steps_cycle)]:
                    wp.launch(k, dim=d, inputs=a, device=dev)

    def reset():
        for i in range(2):
            xs[i].assign(sc.pos0)
            vs[i].assign(zeros)

    reset()
    run(1)  # compile (module load) + warm-up step
    wp.synchronize()
    reset()
    wp.synchronize()
    compile_s = time.perf_counter() - t0

    c0 = time.process_time()
    w0 = time.perf_counter()
    run(args.steps)
    wp.synchronize()
    wall_s = time.perf_counter() - w0
    cpu_s = time.process_time() - c0

    final = xs[args.steps % len(steps_cycle)]
    cc.report(f"warp {wp.config.version} cpu", sc, args.steps, compile_s, wall_s,
              cpu_s, final.numpy(), f"{args.form}/{args.launch}")


if __name__ == "__main__":
    main()
