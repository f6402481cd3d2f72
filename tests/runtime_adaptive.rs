//! Adaptive integrators stop at the round-off floor instead of crawling,
//! and their error norm leaves out components that cannot move.
//!
//! Reproducers: on `chain-20` (springs of 10⁶ N/m, masses of 1 g) dopri5
//! at `rtol = 10⁻¹²`, `atol = 10⁻¹⁵` took steps of ≈ 3·10⁻⁷ s, ten times
//! below what its truncation error asks at that tolerance (at `10⁻⁸` it
//! takes ≈ 2·10⁻⁵): the error estimate is the rounding of the positions
//! (≈ 10⁻¹⁷ m) times the stiffness (10⁹ s⁻²), and shrinking the step only
//! shrinks it linearly — 3·10⁶ steps to reach 1 s. Now the run stops
//! within two probe intervals with `StepBelowRoundoff`, naming the time,
//! the step and the component. And a fixed particle's six components,
//! counted in the RMS norm's `n`, made the same tolerance looser than on
//! the same problem without them.

use phasespace::prelude::*;
use phasespace::sim::force::ForceContext;
use phasespace::sim::scenes::stiff::StiffChain;

/// Steps until the run stops, and how it stops.
fn run_until_stop<P: EmbeddedPair>(
    mut m: AdaptiveRk<P>,
    limit: u64,
) -> (u64, Result<(), SimError>) {
    let mut sys = StiffChain::chain20().system().unwrap();
    let mut result = Ok(());
    while m.stats().accepted < limit && sys.time() < 1.0 {
        if let Err(e) = m.try_step(&mut sys, 1.0) {
            result = Err(e);
            break;
        }
    }
    (m.stats().accepted, result)
}

/// The stiff chain at `rtol = 10⁻¹²`, `atol = 10⁻¹⁵` stops with the typed
/// error after at most 18 probes (73,728 steps, where it took ≈ 3·10⁶
/// before), for both pairs; the limiting component is a velocity of a
/// chain particle (not the anchor's).
#[test]
fn the_stiff_chain_at_a_round_off_tolerance_stops_with_a_typed_error() {
    let limit = 100_000;
    let runs = [
        (
            "dopri5",
            run_until_stop(Dopri5::with_tolerances(1e-12, 1e-15).unwrap(), limit),
        ),
        (
            "dop853",
            run_until_stop(Dop853::with_tolerances(1e-12, 1e-15).unwrap(), limit),
        ),
    ];
    for (name, (steps, result)) in runs {
        match result {
            Err(SimError::StepBelowRoundoff {
                integrator,
                time,
                h,
                component,
            }) => {
                assert_eq!(integrator, name);
                assert!(steps <= 18 * 4096, "{name}: {steps} steps");
                assert!(
                    time > 0.0 && time < 1.0 && h > 0.0,
                    "{name}: t {time} h {h}"
                );
                assert!(
                    component >= 6 && component % 6 >= 3,
                    "{name}: component {component}"
                );
            }
            other => panic!("{name}: {steps} steps, {other:?}"),
        }
    }
}

/// Where the steps are set by the truncation error the probe stays
/// silent: the chain runs to 1 s with dopri5 at `rtol = 10⁻⁸` (≈ 2.1·10⁴
/// steps) and dop853 at `10⁻⁷` (≈ 1.8·10⁴), several probes each. (dop853
/// stops at `10⁻⁸`, where its step count already shows rounding: the
/// probe is conservative.) Measured without the
/// probe, the step counts to 1 s show where rounding takes over: dop853
/// 1.8·10⁴, 3.5·10⁴, 8.7·10⁴, 1.1·10⁶ at `rtol = 10⁻⁷ … 10⁻¹⁰` (an
/// eighth-order method should need 1.33× per decade; it stops at 10⁻¹⁰),
/// dopri5 2.0·10⁴, 2.1·10⁴, 2.7·10⁴, 7.5·10⁴.
#[test]
fn the_stiff_chain_at_an_attainable_tolerance_runs_through() {
    let (steps, result) = run_until_stop(Dopri5::with_tolerances(1e-8, 1e-11).unwrap(), 1_000_000);
    assert!(result.is_ok() && steps > 4096, "{steps} {result:?}");
    let (steps, result) = run_until_stop(Dop853::with_tolerances(1e-7, 1e-10).unwrap(), 1_000_000);
    assert!(result.is_ok() && steps > 4096, "{steps} {result:?}");
}

/// dop853 at `rtol = 10⁻¹⁰` is rounding-limited (above: 13× the steps
/// of 10⁻⁹ instead of 1.33×) and stops.
#[test]
fn dop853_stops_where_its_step_count_shows_rounding() {
    let (steps, result) = run_until_stop(Dop853::with_tolerances(1e-10, 1e-13).unwrap(), 1_000_000);
    assert!(
        matches!(result, Err(SimError::StepBelowRoundoff { .. })) && steps <= 18 * 4096,
        "{steps} {result:?}"
    );
}

/// A spring from particle `a` to an anchor: a point held in the force, or
/// another particle's position. The same arithmetic either way.
#[derive(Clone)]
struct Tether {
    a: usize,
    anchor: Anchor,
    k: f64,
}

#[derive(Clone)]
enum Anchor {
    Point(Vec3),
    Particle(usize),
}

impl Force for Tether {
    type Cache = ();
    fn kind(&self) -> &'static str {
        "tether"
    }
    fn particles(&self) -> &[usize] {
        std::slice::from_ref(&self.a)
    }
    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        let p = match self.anchor {
            Anchor::Point(p) => p,
            Anchor::Particle(i) => ctx.x[i],
        };
        f[self.a] += (ctx.x[self.a] - p) * -self.k;
    }
}

/// The step sequence (times of every accepted step) of `m` to t = 2 s on
/// two particles tethered in a chain to an anchor, the anchor either a
/// fixed particle (listed first, at (0.3, −0.2, 1.7)) or a point.
fn steps<P: EmbeddedPair>(mut m: AdaptiveRk<P>, with_fixed: bool) -> (Vec<f64>, u64) {
    let anchor = Vec3::new(0.3, -0.2, 1.7);
    let mut sys = ParticleSystem::new();
    let off = usize::from(with_fixed);
    if with_fixed {
        sys.add_particle(2.0, anchor, Vec3::zeros()).unwrap();
        sys.fix(0).unwrap();
    }
    sys.add_particle(
        1.0,
        anchor + Vec3::new(0.5, 0.1, 0.0),
        Vec3::new(0.0, 0.3, 0.0),
    )
    .unwrap();
    sys.add_particle(0.5, anchor + Vec3::new(0.9, 0.0, -0.2), Vec3::zeros())
        .unwrap();
    let first = if with_fixed {
        Anchor::Particle(0)
    } else {
        Anchor::Point(anchor)
    };
    sys.add_force(Tether {
        a: off,
        anchor: first,
        k: 40.0,
    })
    .unwrap();
    sys.add_force(Tether {
        a: off + 1,
        anchor: Anchor::Particle(off),
        k: 25.0,
    })
    .unwrap();
    sys.add_force(Gravity::new(Vec3::new(0.0, 0.0, -9.81)))
        .unwrap();
    let mut times = Vec::new();
    while sys.time() < 2.0 {
        let s = m.try_step(&mut sys, 2.0).unwrap();
        times.push(s.t1());
    }
    (times, sys.evaluations())
}

/// A fixed particle's components cannot move and take no part in the
/// error norm: the run with a fixed anchor particle takes the very steps
/// (bit for bit) and evaluations of the same problem with the anchor a
/// point and no such particle, for both pairs. (Counted in `n`, the six
/// zero components loosened the norm by `√(12/18)`: different steps.)
#[test]
fn a_fixed_particle_leaves_the_step_sequence_unchanged() {
    for rtol in [1e-6, 1e-10] {
        let (a, ea) = steps(Dopri5::with_tolerances(rtol, rtol * 1e-3).unwrap(), true);
        let (b, eb) = steps(Dopri5::with_tolerances(rtol, rtol * 1e-3).unwrap(), false);
        assert!(a.len() > 10);
        assert_eq!(a, b, "dopri5 at rtol {rtol}");
        assert_eq!(ea, eb);
        let (a, ea) = steps(Dop853::with_tolerances(rtol, rtol * 1e-3).unwrap(), true);
        let (b, eb) = steps(Dop853::with_tolerances(rtol, rtol * 1e-3).unwrap(), false);
        assert_eq!(a, b, "dop853 at rtol {rtol}");
        assert_eq!(ea, eb);
    }
}
