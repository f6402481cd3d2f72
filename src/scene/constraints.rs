//! The standard behaviour functions a scene file names, in one table.
//!
//! Each entry comes from the generated struct itself (`Distance`,
//! `Angle`, …, see `phasespace_sim::constraint`): its name
//! ([`Constraint::NAME`]), its parameter names
//! ([`Constraint::PARAMETERS`]) and its particle count `N`, and it builds
//! the force with [`Constraint::from_parts`] and
//! [`EnergyForce::new`] — the damped energy force of eq. 2,
//! `fᵢ = (−ks C − kd Ċ) ∂C/∂xᵢ`. A new standard constraint is one line here.
//!
//! The *rest parameter* of a constraint of the form `C = g(x) − p` (`r` of
//! `distance`, `theta0` of `angle`, `a0` of `triangle_area`, `v0` of
//! `tetrahedron_volume`) may be left out of a file: it is then `g(x₀)`,
//! computed as `C` with `p = 0` at the initial positions, so the
//! constraint starts satisfied.

use phasespace_sim::constraint::{
    Angle, Coincidence, Constraint, Distance, MovingPin, PointOnCircle, PointOnPlane,
    TetrahedronVolume, TriangleArea,
};
use phasespace_sim::{EnergyForce, ParticleSystem, SimError, Vec3};

type AddFn = fn(&mut ParticleSystem, &[usize], &[f64], f64, f64) -> Result<(), SimError>;
type ValueFn = fn(&[usize], &[f64], &[Vec3]) -> Option<f64>;

/// A standard constraint that scene files can name.
#[derive(Clone, Copy)]
pub struct ConstraintKind {
    /// The name used in files: the behaviour function's name.
    pub name: &'static str,
    /// Number of particles it takes.
    pub particles: usize,
    /// Its parameters, in the function's order.
    pub parameters: &'static [&'static str],
    /// The parameter that defaults to the value at the initial positions.
    pub rest: Option<&'static str>,
    add: AddFn,
    value: ValueFn,
}

impl std::fmt::Debug for ConstraintKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConstraintKind")
            .field("name", &self.name)
            .field("particles", &self.particles)
            .field("parameters", &self.parameters)
            .finish()
    }
}

impl ConstraintKind {
    /// Add the energy force of this constraint over `particles` (already
    /// checked: `self.particles` of them, in range) with `params` in the
    /// order of [`parameters`](Self::parameters).
    pub fn add(
        &self,
        sys: &mut ParticleSystem,
        particles: &[usize],
        params: &[f64],
        ks: f64,
        kd: f64,
    ) -> Result<(), SimError> {
        (self.add)(sys, particles, params, ks, kd)
    }

    /// The constraint's first component `C` at positions `x` (all particles).
    pub fn value(&self, particles: &[usize], params: &[f64], x: &[Vec3]) -> Option<f64> {
        (self.value)(particles, params, x)
    }
}

fn add<C: Constraint<N, D>, const N: usize, const D: usize>(
    sys: &mut ParticleSystem,
    particles: &[usize],
    params: &[f64],
    ks: f64,
    kd: f64,
) -> Result<(), SimError> {
    let p: [usize; N] = particles
        .try_into()
        .map_err(|_| SimError::InvalidParameter {
            owner: C::NAME,
            parameter: "particles",
            expected: "the constraint's particle count",
            value: particles.len() as f64,
        })?;
    let c = C::from_parts(p, params).ok_or(SimError::InvalidParameter {
        owner: C::NAME,
        parameter: "params",
        expected: "the constraint's parameter count",
        value: params.len() as f64,
    })?;
    sys.add_force(EnergyForce::new(c, ks, kd)).map(|_| ())
}

fn value<C: Constraint<N, D>, const N: usize, const D: usize>(
    particles: &[usize],
    params: &[f64],
    x: &[Vec3],
) -> Option<f64> {
    let p: [usize; N] = particles.try_into().ok()?;
    let c = C::from_parts(p, params)?;
    let xs = p.map(|i| x[i]);
    Some(c.value(&xs, 0.0)[0])
}

const fn entry<C: Constraint<N, D>, const N: usize, const D: usize>(
    rest: Option<&'static str>,
) -> ConstraintKind {
    ConstraintKind {
        name: C::NAME,
        particles: N,
        parameters: C::PARAMETERS,
        rest,
        add: add::<C, N, D>,
        value: value::<C, N, D>,
    }
}

/// Every constraint a scene file can name.
pub const CONSTRAINTS: &[ConstraintKind] = &[
    entry::<Distance, 2, 1>(Some("r")),
    entry::<Coincidence, 2, 3>(None),
    entry::<Angle, 3, 1>(Some("theta0")),
    entry::<TriangleArea, 3, 1>(Some("a0")),
    entry::<TetrahedronVolume, 4, 1>(Some("v0")),
    entry::<PointOnPlane, 1, 1>(None),
    entry::<PointOnCircle, 1, 3>(None),
    entry::<MovingPin, 1, 3>(None),
];

/// The standard constraint named `name`.
pub fn by_name(name: &str) -> Option<&'static ConstraintKind> {
    CONSTRAINTS.iter().find(|k| k.name == name)
}

/// The standard names, for "expected one of …" messages.
pub fn names() -> Vec<&'static str> {
    CONSTRAINTS.iter().map(|k| k.name).collect()
}

/// The constraints a scene file can name: the standard ones
/// ([`CONSTRAINTS`]) and those a program registers under names of its own.
///
/// [`Scene::build_with`](super::Scene::build_with) and
/// [`load_with`](super::load_with) take a registry;
/// [`Scene::build`](super::Scene::build) uses the process's
/// ([`Registry::global`]), which the command (`phasespace::cli::Command`)
/// installs, so that every scene
/// loaded in that process (the viewer's included) sees the registered
/// constraints.
#[derive(Clone, Debug, Default)]
pub struct Registry {
    registered: Vec<(String, ConstraintKind)>,
}

static GLOBAL: std::sync::RwLock<Option<Registry>> = std::sync::RwLock::new(None);

impl Registry {
    /// The standard constraints only.
    pub fn standard() -> Self {
        Self::default()
    }

    /// Register `kind` under `name`; a name already taken (standard or
    /// registered) or empty is an error that says so.
    pub fn register(&mut self, name: &str, kind: ConstraintKind) -> Result<(), String> {
        if name.is_empty() || name.chars().any(|c| c.is_whitespace() || c == '"') {
            return Err(format!(
                "constraint name `{name}`: expected a non-empty name without spaces or quotes"
            ));
        }
        if self.get(name).is_some() {
            return Err(format!(
                "constraint name `{name}` is taken (registered: {})",
                self.names().join(", ")
            ));
        }
        self.registered.push((name.to_string(), kind));
        Ok(())
    }

    /// The constraint named `name`: a registered one, or a standard one.
    pub fn get(&self, name: &str) -> Option<&ConstraintKind> {
        self.registered
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, k)| k)
            .or_else(|| by_name(name))
    }

    /// Every name, standard first then registered in order, for "expected
    /// one of …" messages.
    pub fn names(&self) -> Vec<&str> {
        CONSTRAINTS
            .iter()
            .map(|k| k.name)
            .chain(self.registered.iter().map(|(n, _)| n.as_str()))
            .collect()
    }

    /// The names registered beyond the standard ones.
    pub fn registered_names(&self) -> Vec<&str> {
        self.registered.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// The process's registry: the one last [`install`](Self::install)ed,
    /// or the standard constraints.
    pub fn global() -> Registry {
        GLOBAL
            .read()
            .map(|g| g.clone().unwrap_or_default())
            .unwrap_or_default()
    }

    /// Make this the process's registry ([`Registry::global`]).
    pub fn install(&self) {
        if let Ok(mut g) = GLOBAL.write() {
            *g = Some(self.clone());
        }
    }
}
