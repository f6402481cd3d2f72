//! Conservation laws and closed forms of the runtime core.
//!
//! * Springs alone exert equal and opposite forces (eq. 1: `f_b = −f_a`), so
//!   the total momentum `Σ mᵢ vᵢ` of an isolated system is constant; every
//!   integrator moves it only by rounding.
//! * Gravity alone gives free fall, `x(t) = x₀ + v₀ t + g t²/2`, which
//!   methods of order ≥ 2 reproduce exactly (up to rounding) and explicit
//!   Euler with its known `O(h)` error `g t h / 2`.

use phasespace::prelude::*;

/// A deterministic pseudo-random generator (xorshift64*), so that the tests
/// need no seed management.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn vec(&mut self, s: f64) -> Vec3 {
        Vec3::new(self.range(-s, s), self.range(-s, s), self.range(-s, s))
    }
}

/// A random spring network: 40 particles of varied mass, 120 damped springs.
fn spring_network(rng: &mut Rng) -> ParticleSystem {
    let mut sys = ParticleSystem::new();
    for _ in 0..40 {
        sys.add_particle(rng.range(0.1, 3.0), rng.vec(1.0), rng.vec(0.5))
            .unwrap();
    }
    for _ in 0..120 {
        let a = (rng.next() * 40.0) as usize;
        let b = (a + 1 + (rng.next() * 39.0) as usize) % 40;
        let r = rng.range(0.2, 1.5);
        sys.add_force(DampedSpring::new(
            a,
            b,
            r,
            rng.range(5.0, 50.0),
            rng.range(0.0, 0.5),
        ))
        .unwrap();
    }
    sys
}

#[test]
fn springs_conserve_momentum_for_10000_steps_under_every_integrator() {
    for name in phasespace::integrate::NAMES {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let mut sys = spring_network(&mut rng);
        let p0 = sys.momentum();
        let scale: f64 = sys
            .masses()
            .iter()
            .zip(sys.velocities())
            .map(|(m, v)| m * v.norm())
            .sum();
        let mut integrator = phasespace::integrate::by_name(name).unwrap();
        integrator.run(&mut sys, 1e-3, 10_000).unwrap();
        let drift = (sys.momentum() - p0).norm() / scale;
        assert!(
            drift <= 1e-12,
            "{name}: momentum drift {drift:e} relative to Σ m|v| = {scale}"
        );
    }
}

#[test]
fn free_fall_matches_the_closed_form() {
    let g = Vec3::new(0.0, -9.81, 0.0);
    let (x0, v0) = (Vec3::new(0.5, 10.0, -1.0), Vec3::new(1.0, 2.0, 0.25));
    let (h, steps) = (1e-3, 2000);
    let t = h * steps as f64;
    let exact = x0 + v0 * t + g * (0.5 * t * t);
    for name in phasespace::integrate::NAMES {
        let mut sys = ParticleSystem::new();
        sys.add_particle(2.0, x0, v0).unwrap();
        sys.add_force(Gravity::new(g)).unwrap();
        let mut integrator = phasespace::integrate::by_name(name).unwrap();
        integrator.run(&mut sys, h, steps).unwrap();
        let err = (sys.positions()[0] - exact).norm();
        // Methods of order ≥ 2 integrate a constant acceleration exactly;
        // explicit Euler lags by g t h / 2, symplectic Euler leads by it.
        let expected = match integrator.order() {
            1 => 0.5 * g.norm() * t * h,
            _ => 0.0,
        };
        assert!(
            (err - expected).abs() <= 1e-10,
            "{name}: free-fall error {err:e}, expected {expected:e}"
        );
        let v_err = (sys.velocities()[0] - (v0 + g * t)).norm();
        assert!(v_err <= 1e-10, "{name}: velocity error {v_err:e}");
    }
}

#[test]
fn energy_accounts_add_up_for_a_stretched_spring_under_gravity() {
    let mut sys = ParticleSystem::new();
    let a = sys
        .add_particle(2.0, Vec3::new(0.0, 1.0, 0.0), Vec3::new(3.0, 0.0, 0.0))
        .unwrap();
    let b = sys
        .add_particle(1.0, Vec3::new(0.0, 3.0, 0.0), Vec3::zeros())
        .unwrap();
    sys.add_force(DampedSpring::new(a, b, 1.5, 40.0, 0.3))
        .unwrap();
    sys.add_force(Gravity::earth()).unwrap();
    let e = sys.energy();
    assert!((e.kinetic - 0.5 * 2.0 * 9.0).abs() < 1e-14);
    assert!((e.gravitational - 9.81 * (2.0 * 1.0 + 1.0 * 3.0)).abs() < 1e-12);
    assert!((e.elastic - 0.5 * 40.0 * 0.25).abs() < 1e-12);
    assert!((e.total() - (9.0 + 9.81 * 5.0 + 5.0)).abs() < 1e-12);
}
