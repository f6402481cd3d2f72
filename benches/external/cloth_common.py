"""Shared set-up and report of the cloth-N scene (shared/scenes/README.md §1)
for the external (Taichi, Warp) implementations.

The scene: N x N particles, spacing h = 1/(N-1), particle (i, j) at
(j h, -i h, 0), mass 1/N^2, the two top corners fixed (inverse mass 0).
Springs in the canonical order (structural right, down, the two shears,
bend right, down; each group row-major) with ks = 2000 (16/N)^2 and
kd = 2e-4 ks. Gravity m (0, -9.81, 0), drag -(1/N^2) v. Semi-implicit
Euler, dt = 1/2000 s.
"""

import argparse
import math

import numpy as np

DT = 1.0 / 2000.0
GRAVITY = -9.81


class Scene:
    """The cloth-N constants and arrays (numpy, float64 / int32)."""

    def __init__(self, n):
        if n < 3:
            raise ValueError("N must be >= 3")
        self.n = n
        self.h = 1.0 / (n - 1)
        self.ks = 2000.0 * (16.0 / n) ** 2
        self.kd = 2e-4 * self.ks
        self.mass = 1.0 / (n * n)
        self.cdrag = self.mass * 1.0
        self.np = n * n
        a, b, r = self._springs()
        self.sa, self.sb, self.rest = a, b, r
        self.ns = len(a)
        assert self.ns == 2 * n * (n - 1) + 2 * (n - 1) ** 2 + 2 * n * (n - 2)
        pos = np.zeros((self.np, 3))
        for i in range(n):
            for j in range(n):
                pos[i * n + j] = (j * self.h, -i * self.h, 0.0)
        self.pos0 = pos
        self.inv_mass = np.full(self.np, 1.0 / self.mass)
        self.inv_mass[0] = 0.0
        self.inv_mass[n - 1] = 0.0
        self.corner = (n - 1) * n

    def _springs(self):
        n, h = self.n, self.h
        a, b, r = [], [], []

        def add(pa, pb, rest):
            a.append(pa)
            b.append(pb)
            r.append(rest)

        def p(i, j):
            return i * n + j

        diag = h * math.sqrt(2.0)
        for i in range(n):
            for j in range(n - 1):
                add(p(i, j), p(i, j + 1), h)
        for i in range(n - 1):
            for j in range(n):
                add(p(i, j), p(i + 1, j), h)
        for i in range(n - 1):
            for j in range(n - 1):
                add(p(i, j), p(i + 1, j + 1), diag)
        for i in range(n - 1):
            for j in range(n - 1):
                add(p(i, j + 1), p(i + 1, j), diag)
        for i in range(n):
            for j in range(n - 2):
                add(p(i, j), p(i, j + 2), 2.0 * h)
        for i in range(n - 2):
            for j in range(n):
                add(p(i, j), p(i + 2, j), 2.0 * h)
        return (np.array(a, dtype=np.int32), np.array(b, dtype=np.int32),
                np.array(r, dtype=np.float64))

    def adjacency(self):
        """Per-particle lists (CSR) of (other particle, rest length) for a
        gather formulation. Each particle's springs appear in canonical
        order. The force on p from a spring is the same expression with
        l = x_p - x_other whichever end p is."""
        lists = [[] for _ in range(self.np)]
        for s in range(self.ns):
            a, b, r = int(self.sa[s]), int(self.sb[s]), float(self.rest[s])
            lists[a].append((b, r))
            lists[b].append((a, r))
        start = np.zeros(self.np + 1, dtype=np.int32)
        other, rest = [], []
        for p, lst in enumerate(lists):
            start[p + 1] = start[p] + len(lst)
            for o, r in lst:
                other.append(o)
                rest.append(r)
        return start, np.array(other, dtype=np.int32), np.array(rest)


def parse_args(extra=None):
    """--n N --steps S (and tool-specific extras)."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--steps", type=int, default=2000)
    if extra:
        extra(ap)
    return ap.parse_args()


def report(tool, scene, steps, compile_s, wall_s, cpu_s, pos, formulation):
    """Print the scene's report (key: value lines)."""
    checksum = 0.0
    for p in range(scene.np):
        checksum += float(pos[p, 0]) + float(pos[p, 1]) + float(pos[p, 2])
    sx, sy, sz = (float(pos[:, k].sum()) for k in range(3))
    c = pos[scene.corner]
    print(f"tool: {tool}")
    print(f"formulation: {formulation}")
    print(f"scene: cloth-{scene.n} ({scene.np} particles, {scene.ns} springs)")
    print(f"steps: {steps}")
    print(f"compile_s: {compile_s:.6f}")
    print(f"wall_s: {wall_s:.6f}")
    print(f"cpu_s: {cpu_s:.6f}")
    print(f"ms_per_step: {1e3 * wall_s / steps:.6f}")
    print(f"cpu_ms_per_step: {1e3 * cpu_s / steps:.6f}")
    print(f"steps_per_s: {steps / wall_s:.1f}")
    print(f"springs_per_s: {scene.ns * steps / wall_s:.4e}")
    print(f"checksum: {checksum:.9f}")
    print(f"sumx: {sx:.9f} sumy: {sy:.9f} sumz: {sz:.9f}")
    print(f"corner: {c[0]:.9f} {c[1]:.9f} {c[2]:.9f}")
