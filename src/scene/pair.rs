//! The `Pair` element: spatial pair interactions (reference §4.3) from a
//! scene file, checked and built into one
//! [`PairForce`] per element.
//!
//! # What a `Pair` element becomes
//!
//! Its laws ([`PairLawModel`]) are summed over **one** spatial grid whose
//! cell is the largest of their cutoffs ([`PairLaw::and`]): the blob of
//! issue 5, soft repulsion within `d` plus a weak cohesion out to `1.5 d`,
//! is one element and one grid,
//!
//! ```ron
//! Pair(laws: [SoftRepulsion(stiffness: 20.0, radius: 0.01),
//!             ShortRangeAttraction(strength: 4e-5, range: 0.015)], damping: 4e-3)
//! ```
//!
//! The runtime's force groups are monomorphised (one `Vec` per force type,
//! a static inner loop; DESIGN.md), so a law chosen at run time is turned
//! into its concrete type here: one law gives `PairForce<L>`, two give
//! `PairForce<Combined<A, B>>`, for each of the four law kinds — sixteen
//! pairs of types, each as fast as the same force written in Rust. More
//! than two laws in one element are refused (write a second `Pair`: it
//! gets its own grid).
//!
//! A `Constraint` law names a two-particle behaviour function with scalar
//! `C` ([`PAIR_CONSTRAINTS`]; of the standard ones, `distance`), used as
//! the damped force of eq. 2 between every pair within the cutoff
//! ([`ConstraintPair`]), optionally one-sided (active while `C < 0`).
//!
//! # Checks
//!
//! Every value is checked here, before the runtime sees it, so that each
//! error names the field that holds it (`elements[3].laws[1].range`):
//! stiffnesses and depths finite and `≥ 0`, sizes and cutoffs finite and
//! `> 0`, the damping finite and `≥ 0`, the subset's indices in range and
//! listed once, the behaviour function known, of two particles, with
//! every parameter given and finite.

use super::build::{check_index, field, BuildError, PathStep};
use super::model::{Element, PairLawModel, Scene};
use phasespace_sim::constraint::{Constraint, Distance};
use phasespace_sim::spatial::{
    ConstraintPair, LennardJones, PairForce, PairLaw, ShortRangeAttraction, SoftRepulsion,
};
use phasespace_sim::{ParticleSystem, SimError};
use std::collections::BTreeMap;

/// Most laws one `Pair` element sums on its grid.
pub const MAX_LAWS: usize = 2;

type PairBuild = fn(&[f64], f64, f64, f64, bool) -> Result<Law, SimError>;

/// A behaviour function a `Constraint` pair law can name: two particles,
/// scalar `C` (a [`Constraint<2, 1>`]).
#[derive(Clone, Copy)]
pub struct PairConstraint {
    /// The name used in files.
    pub name: &'static str,
    /// Its parameters, in the function's order.
    pub parameters: &'static [&'static str],
    build: PairBuild,
}

fn constraint_law<C: Constraint<2, 1>>(
    params: &[f64],
    ks: f64,
    kd: f64,
    cutoff: f64,
    one_sided: bool,
) -> Result<ConstraintPair<C>, SimError> {
    let law = ConstraintPair::<C>::from_parameters(params, ks, kd, cutoff)?;
    Ok(if one_sided { law.one_sided() } else { law })
}

/// Every behaviour function a pair law can name. A new one is a line here
/// and a variant of [`Law`].
pub const PAIR_CONSTRAINTS: &[PairConstraint] = &[PairConstraint {
    name: Distance::NAME,
    parameters: Distance::PARAMETERS,
    build: |p, ks, kd, cutoff, one_sided| {
        constraint_law::<Distance>(p, ks, kd, cutoff, one_sided).map(Law::Distance)
    },
}];

/// A pair law of a file as its runtime type.
#[derive(Clone, Debug)]
pub enum Law {
    /// [`SoftRepulsion`].
    Soft(SoftRepulsion),
    /// [`LennardJones`].
    LennardJones(LennardJones),
    /// [`ShortRangeAttraction`].
    Attraction(ShortRangeAttraction),
    /// [`ConstraintPair`] of [`Distance`].
    Distance(ConstraintPair<Distance>),
}

/// Something generic over the law's type (a generic closure).
trait WithLaw {
    fn with<L: PairLaw>(self, law: L) -> Result<(), SimError>;
}

impl Law {
    fn apply<W: WithLaw>(self, w: W) -> Result<(), SimError> {
        match self {
            Law::Soft(l) => w.with(l),
            Law::LennardJones(l) => w.with(l),
            Law::Attraction(l) => w.with(l),
            Law::Distance(l) => w.with(l),
        }
    }
}

/// Add `PairForce<L>` to the system.
struct AddForce<'a> {
    sys: &'a mut ParticleSystem,
    on: Vec<usize>,
    damping: f64,
}

impl WithLaw for AddForce<'_> {
    fn with<L: PairLaw>(self, law: L) -> Result<(), SimError> {
        let force = PairForce::new(law).on(self.on).with_damping(self.damping);
        self.sys.add_force(force).map(|_| ())
    }
}

/// Pair the first law with the second, then add.
struct WithSecond<'a> {
    second: Law,
    add: AddForce<'a>,
}

impl WithLaw for WithSecond<'_> {
    fn with<A: PairLaw>(self, first: A) -> Result<(), SimError> {
        self.second.apply(Combine {
            first,
            add: self.add,
        })
    }
}

struct Combine<'a, A> {
    first: A,
    add: AddForce<'a>,
}

impl<A: PairLaw> WithLaw for Combine<'_, A> {
    fn with<B: PairLaw>(self, second: B) -> Result<(), SimError> {
        self.add.with(self.first.and(second))
    }
}

/// `elements[k]` followed by `sub`.
fn at(k: usize, sub: &[PathStep]) -> Vec<PathStep> {
    let mut p = vec![field("elements"), PathStep::Item(k)];
    p.extend_from_slice(sub);
    p
}

/// A value that must be finite and `≥ 0` (`positive`: `> 0`).
fn check_value(
    path: Vec<PathStep>,
    name: &str,
    value: f64,
    positive: bool,
    unit: &str,
) -> Result<(), BuildError> {
    let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
    if ok {
        return Ok(());
    }
    Err(BuildError::new(
        path,
        format!("invalid {name} {value}"),
        format!(
            "a {}, finite {name} ({unit})",
            if positive { "positive" } else { "non-negative" }
        ),
    ))
}

/// Check one law (item `j` of element `k`'s `laws`) and make its runtime value.
fn law(k: usize, j: usize, model: &PairLawModel) -> Result<Law, BuildError> {
    let here = |name: &str| at(k, &[field("laws"), PathStep::Item(j), field(name)]);
    let value = |name: &str, v: f64, positive: bool, unit: &str| {
        check_value(here(name), name, v, positive, unit)
    };
    let built = match model {
        PairLawModel::SoftRepulsion { stiffness, radius } => {
            value("stiffness", *stiffness, false, "N/m")?;
            value("radius", *radius, true, "m")?;
            SoftRepulsion::new(*stiffness, *radius).map(Law::Soft)
        }
        PairLawModel::LennardJones {
            epsilon,
            sigma,
            cutoff,
        } => {
            value("epsilon", *epsilon, false, "J")?;
            value("sigma", *sigma, true, "m")?;
            value("cutoff", *cutoff, true, "m")?;
            LennardJones::new(*epsilon, *sigma, *cutoff).map(Law::LennardJones)
        }
        PairLawModel::ShortRangeAttraction { strength, range } => {
            value("strength", *strength, false, "J")?;
            value("range", *range, true, "m")?;
            ShortRangeAttraction::new(*strength, *range).map(Law::Attraction)
        }
        PairLawModel::Constraint {
            name,
            params,
            ks,
            kd,
            cutoff,
            one_sided,
        } => {
            let kind = constraint(k, j, name)?;
            let values = parameters(k, j, kind, params)?;
            value("ks", *ks, false, "N/m")?;
            value("kd", *kd, false, "N·s/m")?;
            value("cutoff", *cutoff, true, "m")?;
            (kind.build)(&values, *ks, *kd, *cutoff, *one_sided)
        }
    };
    built.map_err(|e| {
        BuildError::new(
            at(k, &[field("laws"), PathStep::Item(j)]),
            e.to_string(),
            "a valid pair law",
        )
    })
}

/// The behaviour function named `name`, or an error on the name that says
/// which functions a pair can use.
fn constraint(k: usize, j: usize, name: &str) -> Result<&'static PairConstraint, BuildError> {
    if let Some(c) = PAIR_CONSTRAINTS.iter().find(|c| c.name == name) {
        return Ok(c);
    }
    let choices = PAIR_CONSTRAINTS
        .iter()
        .map(|c| c.name)
        .collect::<Vec<_>>()
        .join(", ");
    let message = match super::constraints::by_name(name) {
        Some(other) => format!(
            "`{name}` takes {} particles{}: a pair law needs a behaviour function of two particles with scalar C",
            other.particles,
            if other.particles == 2 { " and a vector C" } else { "" }
        ),
        None => format!("unknown pair constraint `{name}`"),
    };
    Err(BuildError::new(
        at(k, &[field("laws"), PathStep::Item(j), field("name")]),
        message,
        format!("one of {choices}"),
    ))
}

/// The parameter values in the function's order; every one must be given.
fn parameters(
    k: usize,
    j: usize,
    kind: &PairConstraint,
    params: &BTreeMap<String, f64>,
) -> Result<Vec<f64>, BuildError> {
    let law_path = |sub: &[PathStep]| {
        let mut p = vec![field("laws"), PathStep::Item(j)];
        p.extend_from_slice(sub);
        at(k, &p)
    };
    let list = kind.parameters.join(", ");
    if let Some(unknown) = params
        .keys()
        .find(|p| !kind.parameters.contains(&p.as_str()))
    {
        return Err(BuildError::new(
            law_path(&[field("params"), field(unknown)]),
            format!("`{}` has no parameter `{unknown}`", kind.name),
            format!("parameters {list}"),
        ));
    }
    let mut values = Vec::with_capacity(kind.parameters.len());
    for p in kind.parameters {
        let Some(&v) = params.get(*p) else {
            return Err(BuildError::new(
                law_path(&[field("name")]),
                format!("`{}` as a pair law needs parameter `{p}`", kind.name),
                format!(
                    "params with {list} (a pair has no initial configuration to take them from)"
                ),
            ));
        };
        if !v.is_finite() {
            return Err(BuildError::new(
                law_path(&[field("params"), field(p)]),
                format!("parameter `{p}` = {v} is not finite"),
                "a finite number",
            ));
        }
        values.push(v);
    }
    Ok(values)
}

/// Check element `k`, a `Pair` of `laws` among `on` (all when empty) with
/// `damping`, in a scene of `n` particles, and add its force.
pub(super) fn add(
    sys: &mut ParticleSystem,
    k: usize,
    laws: &[PairLawModel],
    on: &[usize],
    damping: f64,
    n: usize,
) -> Result<(), BuildError> {
    if laws.is_empty() || laws.len() > MAX_LAWS {
        return Err(BuildError::new(
            at(k, &[field("laws")]),
            format!("a Pair has {} laws", laws.len()),
            format!(
                "1 to {MAX_LAWS} laws summed on one grid (another Pair element adds more, on its own grid)"
            ),
        ));
    }
    let mut seen = vec![false; n];
    for (j, &p) in on.iter().enumerate() {
        check_index(k, &[field("on"), PathStep::Item(j)], p, n)?;
        if std::mem::replace(&mut seen[p], true) {
            return Err(BuildError::new(
                at(k, &[field("on"), PathStep::Item(j)]),
                format!("particle {p} is listed twice"),
                "each particle at most once",
            ));
        }
    }
    check_value(
        at(k, &[field("damping")]),
        "damping",
        damping,
        false,
        "N·s/m",
    )?;
    let mut built = Vec::with_capacity(laws.len());
    for (j, model) in laws.iter().enumerate() {
        built.push(law(k, j, model)?);
    }
    let add = AddForce {
        sys,
        on: on.to_vec(),
        damping,
    };
    let mut it = built.into_iter();
    let first = it.next().expect("checked: at least one law");
    let result = match it.next() {
        None => first.apply(add),
        Some(second) => first.apply(WithSecond { second, add }),
    };
    result.map_err(|e| BuildError::new(at(k, &[]), e.to_string(), "a valid pair interaction"))
}

/// The law's name as the report shows it.
pub fn law_name(model: &PairLawModel) -> String {
    match model {
        PairLawModel::SoftRepulsion { .. } => "soft repulsion".into(),
        PairLawModel::LennardJones { .. } => "Lennard-Jones".into(),
        PairLawModel::ShortRangeAttraction { .. } => "short-range attraction".into(),
        PairLawModel::Constraint {
            name, one_sided, ..
        } => format!("{}{name}", if *one_sided { "one-sided " } else { "" }),
    }
}

/// The law's cutoff (m).
pub fn cutoff(model: &PairLawModel) -> f64 {
    match model {
        PairLawModel::SoftRepulsion { radius, .. } => *radius,
        PairLawModel::LennardJones { cutoff, .. } => *cutoff,
        PairLawModel::ShortRangeAttraction { range, .. } => *range,
        PairLawModel::Constraint { cutoff, .. } => *cutoff,
    }
}

/// What the spatial grids of a scene do, one phrase per `Pair` element
/// ("soft repulsion + short-range attraction within 0.015 m among all 400
/// particles"); empty for a scene without pair interactions.
pub fn grids(scene: &Scene) -> Vec<String> {
    let n = scene.particle_count();
    scene
        .elements
        .iter()
        .filter_map(|e| match e {
            Element::Pair { laws, on, .. } => {
                let names: Vec<String> = laws.iter().map(law_name).collect();
                let cell = laws.iter().map(cutoff).fold(0.0, f64::max);
                let among = if on.is_empty() {
                    format!("all {n} particles")
                } else {
                    format!("{} particles", on.len())
                };
                Some(format!(
                    "{} within {cell} m among {among}",
                    names.join(" + ")
                ))
            }
            _ => None,
        })
        .collect()
}
