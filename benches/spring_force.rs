//! Group `spring_force`: the force of 100,000 distance springs on the same
//! storage, hand-written (eq. 1, `DampedSpring`) against generated
//! (`#[constraint]` distance, `EnergyForce<Distance, 2, 1>`). Target: the
//! generated force within 1.05× of the hand-written one.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;
use std::hint::black_box;

const SPRINGS: usize = 100_000;
const PARTICLES: usize = 50_000;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn spring_force(c: &mut Criterion) {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let x: Vec<Vec3> = (0..PARTICLES)
        .map(|_| Vec3::new(rng.unit(), rng.unit(), rng.unit()))
        .collect();
    let v: Vec<Vec3> = (0..PARTICLES)
        .map(|_| Vec3::new(rng.unit(), rng.unit(), rng.unit()))
        .collect();
    let mass = vec![1.0; PARTICLES];
    // Neighbouring pairs, like a chain or a cloth row: the same pairs for both.
    let pairs: Vec<(usize, usize, f64)> = (0..SPRINGS)
        .map(|s| {
            let a = s % PARTICLES;
            let b = (a + 1 + (s / PARTICLES) * 7) % PARTICLES;
            (a, b, 0.5 + 0.25 * rng.unit())
        })
        .collect();
    let hand: Vec<DampedSpring> = pairs
        .iter()
        .map(|&(a, b, r)| DampedSpring::new(a, b, r, 100.0, 0.5))
        .collect();
    let generated: Vec<EnergyForce<Distance, 2, 1>> = pairs
        .iter()
        .map(|&(a, b, r)| {
            Distance {
                particles: [a, b],
                r,
            }
            .spring(100.0, 0.5)
        })
        .collect();
    let ctx = ForceContext {
        x: &x,
        v: &v,
        mass: &mass,
        t: 0.0,
    };
    let mut f = vec![Vec3::zeros(); PARTICLES];
    let mut group = c.benchmark_group("spring_force");
    group.throughput(Throughput::Elements(SPRINGS as u64));
    group.bench_function("handwritten", |bench| {
        let mut cache = Default::default();
        <DampedSpring as Force>::prepare(&hand, &mut cache);
        bench.iter(|| {
            f.iter_mut().for_each(|e| *e = Vec3::zeros());
            DampedSpring::apply_all(black_box(&hand), &mut cache, &ctx, &mut f);
            black_box(&f);
        })
    });
    group.bench_function("generated", |bench| {
        let mut cache = ();
        bench.iter(|| {
            f.iter_mut().for_each(|e| *e = Vec3::zeros());
            EnergyForce::apply_all(black_box(&generated), &mut cache, &ctx, &mut f);
            black_box(&f);
        })
    });
    group.finish();
}

criterion_group!(benches, spring_force);
criterion_main!(benches);
