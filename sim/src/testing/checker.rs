//! The seeded checker: random states, the derivative check at each, and
//! the comparison of a force with its closed-form law.

use super::check::{check_drawn, Outcome, QuantityStats};
use super::error::{CheckError, Mismatch, StateDump};
use super::jacobian::check_jacobians_at;
use super::probe::{force_at_state, State};
use super::rng::Rng;
use super::sample::{degenerate, Degeneracy};
use crate::constraint::Constraint;
use crate::force::Force;
use crate::Vec3;
use std::fmt;

/// A state filter: positions and velocities of the constraint's particles
/// (or of the system), and the time; `false` excludes the state.
type Filter = Box<dyn Fn(&[Vec3], &[Vec3], f64) -> bool>;

/// Draws random states from a seed and checks a constraint's derivatives
/// or a force's law at each.
///
/// Positions are uniform in the box `[−r, r]³` (`r = 1` unless
/// [`positions_within`](Checker::positions_within)), velocities in
/// `[−s, s]³` (`s = 1`), times in `[0, 2)`; one state in four is
/// near-degenerate (two particles a distance `δ ∈ [10⁻⁴, 10⁻²) r` apart,
/// or a particle that close to the line or the plane through others;
/// [`near_degenerate(false)`](Checker::near_degenerate) opts out). A check
/// fails on the first entry that disagrees, and also when fewer than half
/// of the states could be compared.
///
/// ```
/// use phasespace_sim::constraint::Distance;
/// use phasespace_sim::testing::Checker;
///
/// let report = Checker::new(1).check(&Distance { particles: [0, 1], r: 0.5 })?;
/// assert_eq!(report.drawn, 256);
/// println!("{report}");
/// # Ok::<(), phasespace_sim::testing::CheckError>(())
/// ```
pub struct Checker {
    seed: u64,
    states: usize,
    near_degenerate: bool,
    box_half: f64,
    speed: f64,
    times: (f64, f64),
    law_tolerance: f64,
    filter: Option<Filter>,
}

impl fmt::Debug for Checker {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Checker")
            .field("seed", &self.seed)
            .field("states", &self.states)
            .field("near_degenerate", &self.near_degenerate)
            .field("box_half", &self.box_half)
            .field("speed", &self.speed)
            .field("times", &self.times)
            .field("law_tolerance", &self.law_tolerance)
            .field("filter", &self.filter.is_some())
            .finish()
    }
}

/// What a check compared: states drawn and used, and per quantity the
/// entries, steps and tolerances.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// The constraint's or force's name.
    pub owner: &'static str,
    /// The seed.
    pub seed: u64,
    /// States drawn.
    pub drawn: usize,
    /// States compared in full.
    pub checked: usize,
    /// Of those, near-degenerate ones.
    pub near_degenerate: usize,
    /// States skipped because the code gave a non-finite value there.
    pub singular: usize,
    /// States skipped because a derivative did not converge there.
    pub unresolved: usize,
    /// States the filter excluded.
    pub filtered: usize,
    /// Per quantity compared.
    pub quantities: Vec<QuantityStats>,
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "`{}`, seed {}: {} of {} states checked ({} near-degenerate); skipped {} singular, \
             {} unresolved, {} filtered",
            self.owner,
            self.seed,
            self.checked,
            self.drawn,
            self.near_degenerate,
            self.singular,
            self.unresolved,
            self.filtered
        )?;
        writeln!(
            f,
            "  {:<18} {:>9} {:>21} {:>14} {:>9}",
            "quantity", "entries", "steps", "max rel. tol", "worst"
        )?;
        for q in &self.quantities {
            let steps = q
                .steps
                .map_or("—".to_string(), |(a, b)| format!("{a:.1e} … {b:.1e}"));
            writeln!(
                f,
                "  {:<18} {:>9} {:>21} {:>14.1e} {:>9.3}",
                q.name, q.entries, steps, q.max_relative_tolerance, q.worst
            )?;
        }
        Ok(())
    }
}

impl Report {
    fn new(owner: &'static str, seed: u64) -> Self {
        Self {
            owner,
            seed,
            drawn: 0,
            checked: 0,
            near_degenerate: 0,
            singular: 0,
            unresolved: 0,
            filtered: 0,
            quantities: Vec::new(),
        }
    }

    fn add(&mut self, stats: &[QuantityStats]) {
        for s in stats {
            match self.quantities.iter_mut().find(|q| q.name == s.name) {
                Some(q) => q.merge(s),
                None => self.quantities.push(s.clone()),
            }
        }
    }

    fn enough(self) -> Result<Report, CheckError> {
        let needed = (self.drawn - self.filtered).div_ceil(2).max(1);
        if self.checked >= needed {
            return Ok(self);
        }
        Err(CheckError::TooFewStates {
            owner: self.owner,
            drawn: self.drawn,
            checked: self.checked,
            singular: self.singular,
            unresolved: self.unresolved,
            filtered: self.filtered,
            needed,
        })
    }
}

impl Checker {
    /// A checker drawing 256 states from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            states: 256,
            near_degenerate: true,
            box_half: 1.0,
            speed: 1.0,
            times: (0.0, 2.0),
            law_tolerance: 1e-9,
            filter: None,
        }
    }

    /// Draw `n` states.
    pub fn states(mut self, n: usize) -> Self {
        self.states = n;
        self
    }

    /// Whether one state in four is near-degenerate (default `true`).
    pub fn near_degenerate(mut self, on: bool) -> Self {
        self.near_degenerate = on;
        self
    }

    /// Positions uniform in `[−r, r]³`.
    pub fn positions_within(mut self, r: f64) -> Self {
        self.box_half = r;
        self
    }

    /// Velocities uniform in `[−s, s]³`.
    pub fn speeds_within(mut self, s: f64) -> Self {
        self.speed = s;
        self
    }

    /// Times uniform in `[t0, t1)`.
    pub fn times(mut self, t0: f64, t1: f64) -> Self {
        self.times = (t0, t1);
        self
    }

    /// Relative tolerance of [`check_law`](Checker::check_law): each
    /// component within `tol` times the largest force of the state
    /// (default `10⁻⁹`).
    pub fn law_tolerance(mut self, tol: f64) -> Self {
        self.law_tolerance = tol;
        self
    }

    /// Check only states where `keep(x, v, t)` holds (for example, away
    /// from a branch cut the function has on purpose).
    pub fn only(mut self, keep: impl Fn(&[Vec3], &[Vec3], f64) -> bool + 'static) -> Self {
        self.filter = Some(Box::new(keep));
        self
    }

    fn draw_state(
        &self,
        rng: &mut Rng,
        index: usize,
        n: usize,
        on: &[usize],
    ) -> (Vec<Vec3>, Vec<Vec3>, f64, Option<Degeneracy>) {
        let mut x: Vec<Vec3> = (0..n).map(|_| rng.vec3(self.box_half)).collect();
        let v: Vec<Vec3> = (0..n).map(|_| rng.vec3(self.speed)).collect();
        let t = rng.uniform(self.times.0, self.times.1);
        let kind = (self.near_degenerate && on.len() >= 2 && index % 4 == 3)
            .then(|| degenerate(rng, &mut x, on, self.box_half));
        (x, v, t, kind)
    }

    fn kept(&self, x: &[Vec3], v: &[Vec3], t: f64) -> bool {
        self.filter.as_ref().is_none_or(|keep| keep(x, v, t))
    }

    /// Check the derivatives of `constraint` (its own parameters) at every
    /// state: see [`check_state`](super::check_state) for what is compared.
    ///
    /// # Errors
    ///
    /// [`CheckError::Mismatch`] naming the first entry that disagrees, its
    /// value, the reference and the state; [`CheckError::TooFewStates`]
    /// when fewer than half of the states not filtered out could be compared.
    pub fn check<C: Constraint<N, D>, const N: usize, const D: usize>(
        &self,
        constraint: &C,
    ) -> Result<Report, CheckError> {
        self.check_with(|_| constraint.clone())
    }

    /// As [`check`](Checker::check), with the constraint (its parameters)
    /// drawn for each state by `make` from the checker's generator.
    ///
    /// ```
    /// use phasespace_sim::constraint::Angle;
    /// use phasespace_sim::testing::Checker;
    ///
    /// Checker::new(2).check_with(|rng| Angle { particles: [0, 1, 2], theta0: rng.uniform(0.5, 2.5) })?;
    /// # Ok::<(), phasespace_sim::testing::CheckError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// As [`check`](Checker::check).
    pub fn check_with<C: Constraint<N, D>, const N: usize, const D: usize>(
        &self,
        mut make: impl FnMut(&mut Rng) -> C,
    ) -> Result<Report, CheckError> {
        let mut rng = Rng::new(self.seed);
        let mut report = Report::new(C::NAME, self.seed);
        let slots: Vec<usize> = (0..N).collect();
        for index in 0..self.states {
            let c = make(&mut rng);
            let (x, v, t, kind) = self.draw_state(&mut rng, index, N, &slots);
            report.drawn += 1;
            if !self.kept(&x, &v, t) {
                report.filtered += 1;
                continue;
            }
            let x: [Vec3; N] = std::array::from_fn(|i| x[i]);
            let v: [Vec3; N] = std::array::from_fn(|i| v[i]);
            match check_drawn(&c, &x, &v, t, Some((index, kind)))? {
                Outcome::Checked(stats) => {
                    report.checked += 1;
                    report.near_degenerate += kind.is_some() as usize;
                    report.add(&stats);
                }
                Outcome::Singular(_) => report.singular += 1,
                Outcome::Unresolved(_) => report.unresolved += 1,
            }
        }
        report.enough()
    }

    /// Compare `force` with a closed-form law at every state: `law(state)`
    /// returns the force on each particle of the system, whose size is one
    /// past the force's largest particle index (3 for a force on every
    /// particle), with masses uniform in `[0.5, 2)` kg. Each component must
    /// agree to the [law tolerance](Checker::law_tolerance) times the
    /// largest force of the state; states where both are non-finite are
    /// skipped as singular.
    ///
    /// # Errors
    ///
    /// [`CheckError::Mismatch`] naming the particle and axis (`f[1].z`),
    /// both values and the state; the errors of
    /// [`force_at_state`](super::force_at_state); too few states.
    pub fn check_law<F: Force>(
        &self,
        force: &F,
        law: impl Fn(&State) -> Vec<Vec3>,
    ) -> Result<Report, CheckError> {
        let mut rng = Rng::new(self.seed);
        let mut on: Vec<usize> = force.particles().to_vec();
        on.sort_unstable();
        on.dedup();
        let n = on.last().map_or(3, |&m| m + 1);
        let mut report = Report::new(force.kind(), self.seed);
        let mut stats = QuantityStats {
            name: "force against law",
            entries: 0,
            steps: None,
            max_relative_tolerance: self.law_tolerance,
            worst: 0.0,
        };
        for index in 0..self.states {
            let (x, v, t, kind) = self.draw_state(&mut rng, index, n, &on);
            let mass: Vec<f64> = (0..n).map(|_| rng.uniform(0.5, 2.0)).collect();
            report.drawn += 1;
            if !self.kept(&x, &v, t) {
                report.filtered += 1;
                continue;
            }
            let state = State { x, v, mass, t };
            let got = force_at_state(force, &state)?;
            let want = law(&state);
            if want.len() != n {
                return Err(CheckError::State(format!(
                    "the law returned {} forces for a system of {n} particles",
                    want.len()
                )));
            }
            let finite = |f: &[Vec3]| f.iter().all(|p| p.iter().all(|e| e.is_finite()));
            if !finite(&got) && !finite(&want) {
                report.singular += 1;
                continue;
            }
            let scale = got.iter().chain(&want).fold(0.0f64, |m, f| m.max(f.norm()));
            let tol = self.law_tolerance * scale;
            for i in 0..n {
                for a in 0..3 {
                    let diff = (got[i][a] - want[i][a]).abs();
                    stats.entries += 1;
                    if diff <= tol {
                        if tol > 0.0 {
                            stats.worst = stats.worst.max(diff / tol);
                        }
                        continue;
                    }
                    return Err(Mismatch {
                        owner: force.kind(),
                        entry: format!("f[{i}].{}", ['x', 'y', 'z'][a]),
                        value: got[i][a],
                        reference: "the law",
                        expected: want[i][a],
                        tolerance: tol,
                        step: None,
                        state: StateDump {
                            x: state.x.clone(),
                            v: state.v.clone(),
                            t: state.t,
                            parameters: vec![],
                            drawn: Some((index, kind)),
                        },
                    }
                    .into());
                }
            }
            report.checked += 1;
            report.near_degenerate += kind.is_some() as usize;
        }
        report.add(&[stats]);
        report.enough()
    }

    /// Compare the Jacobian blocks `force` adds for implicit integrators
    /// ([`Force::add_jacobians`] in [`Stiffness::Exact`](crate::force::Stiffness::Exact)
    /// mode) with central differences of the force in every position and
    /// velocity coordinate, on the states of [`check_law`](Checker::check_law).
    ///
    /// ```
    /// use phasespace_sim::{testing::Checker, DampedSpring};
    ///
    /// Checker::new(3).check_force_jacobians(&DampedSpring::new(0, 1, 0.5, 40.0, 0.2))?;
    /// # Ok::<(), phasespace_sim::testing::CheckError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// [`CheckError::Mismatch`] naming the block entry
    /// (`∂f/∂x[i][j].ab = ∂f_i.a/∂x_j.b`), both values and the state; the
    /// errors of [`force_at_state`](super::force_at_state); too few states.
    pub fn check_force_jacobians<F: Force>(&self, force: &F) -> Result<Report, CheckError> {
        let mut rng = Rng::new(self.seed);
        let mut on: Vec<usize> = force.particles().to_vec();
        on.sort_unstable();
        on.dedup();
        let n = on.last().map_or(3, |&m| m + 1);
        let mut report = Report::new(force.kind(), self.seed);
        for index in 0..self.states {
            let (x, v, t, kind) = self.draw_state(&mut rng, index, n, &on);
            let mass: Vec<f64> = (0..n).map(|_| rng.uniform(0.5, 2.0)).collect();
            report.drawn += 1;
            if !self.kept(&x, &v, t) {
                report.filtered += 1;
                continue;
            }
            match check_jacobians_at(force, &State { x, v, mass, t }, Some((index, kind)))? {
                Outcome::Checked(stats) => {
                    report.checked += 1;
                    report.near_degenerate += kind.is_some() as usize;
                    report.add(&stats);
                }
                Outcome::Singular(_) => report.singular += 1,
                Outcome::Unresolved(_) => report.unresolved += 1,
            }
        }
        report.enough()
    }

    /// [`check_law`](Checker::check_law), panicking with the mismatch (or
    /// other error) as its message: for tests.
    ///
    /// # Panics
    ///
    /// When the check fails.
    pub fn assert_matches_law<F: Force>(
        &self,
        force: &F,
        law: impl Fn(&State) -> Vec<Vec3>,
    ) -> Report {
        match self.check_law(force, law) {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        }
    }
}

/// [`Checker::assert_matches_law`] with the default checker of seed 0.
///
/// ```
/// use phasespace_sim::testing::{assert_matches_law, State};
/// use phasespace_sim::{Gravity, Vec3};
///
/// let g = Vec3::new(0.0, -9.81, 0.0);
/// assert_matches_law(&Gravity::new(g), |s: &State| s.mass.iter().map(|m| g * *m).collect());
/// ```
///
/// # Panics
///
/// When the force and the law disagree (the message names the particle,
/// the axis, both values and the state) or too few states could be compared.
pub fn assert_matches_law<F: Force>(force: &F, law: impl Fn(&State) -> Vec<Vec3>) -> Report {
    Checker::new(0).assert_matches_law(force, law)
}
