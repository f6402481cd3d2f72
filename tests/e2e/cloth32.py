#!/usr/bin/env python3
"""Writes the cloth-32 scene with collisions to the path given (used by
viewer.sh and viewer_frame_time.sh): the cloth-32 benchmark (shared/scenes
section 1: 1 024 particles, 5 826 structural, shear and bend springs,
symplectic Euler at dt = 1/2000 s), pinned at one top corner only so that it
swings down into a floor at y = -1.2 m and a wall at x = -0.5 m, where it
piles up and rests; collisions by displacement.

With --two-pins (after the path): the benchmark as it is, both top corners
fixed and no planes (the grab test of viewer.sh)."""
import math, sys
two_pins = "--two-pins" in sys.argv[2:]
n = 32; h = 1 / (n - 1); m = 1 / n**2
ks = 2000 * (16 / n) ** 2; kd = 2e-4 * ks
p = lambda i, j: i * n + j
el = [f"Particle(mass: {m!r}, x: ({j*h!r}, {-i*h!r}, 0.0))" for i in range(n) for j in range(n)]
el += ["Fixed(particle: 0)"] + ([f"Fixed(particle: {n - 1})"] if two_pins else [])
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
if not two_pins:
    el += ["Plane(point: (0.0, -1.2, 0.0), normal: (0.0, 1.0, 0.0), restitution: 0.2, friction: Linear(k_f: 0.5))",
           "Plane(point: (-0.5, 0.0, 0.0), normal: (1.0, 0.0, 0.0), restitution: 0.2)"]
el += ["Gravity(g: (0.0, -9.81, 0.0))", f"Drag(k: {m!r})"]
open(sys.argv[1], "w").write(
    'Scene(name: "cloth-32-floor", duration: 10.0,\n'
    '    integrator: (name: "symplectic-euler", dt: 0.0005, collisions: Displace),\n'
    '    elements: [\n        ' + ",\n        ".join(el) + ",\n    ],\n)\n")
