//! Build a [`ParticleSystem`] from a [`Scene`], checking every value.
//!
//! Particles are added first, in file order, so that any element may refer
//! to any particle. The other elements follow in file order, each mapped
//! to exactly one runtime object:
//!
//! | element | runtime object |
//! |---|---|
//! | `Particle` | [`ParticleSystem::add_particle`] |
//! | `Fixed` | [`Fixed`] controller |
//! | `Motor` | [`CircleMotor`] controller |
//! | `Spring` | [`DampedSpring`] (eq. 1) |
//! | `Constraint` | [`EnergyForce`](phasespace_sim::EnergyForce) of a standard constraint (eq. 2) |
//! | `Plane` | [`PlaneCollider`] |
//! | `Pair` | [`PairForce`](phasespace_sim::spatial::PairForce) of its laws on one grid ([`pair`](super::pair)) |
//! | `Gravity`, `Drag` | [`Gravity`], [`Drag`] |
//!
//! Nothing else is added: a scene without planes has no collider set, a
//! scene without springs no spring group, a scene without `Pair` builds no
//! spatial grid. Every check of the runtime (mass,
//! finiteness, index ranges, plane normals, restitution, friction) applies;
//! its error is placed on the field that holds the offending value.
//!
//! The loader also refuses, at the offending value, what the runtime would
//! find only when stepping or not at all: a mass whose inverse `1/m` is not
//! finite (subnormal), a spring or constraint listing one particle twice
//! (its direction is `0/0`), a second controller (`Fixed` or `Motor`) on
//! one particle, a motor whose circle `|cᵢ| + R` or speed `R ω`
//! overflows, and a relative tolerance not above `10 ε`.

use super::constraints;
use super::model::{Element, FrictionModel, Scene, V3};
use phasespace_sim::collide::{Friction, PlaneCollider};
use phasespace_sim::{
    CircleMotor, DampedSpring, Drag, Fixed, Gravity, ParticleSystem, SimError, Vec3,
};
use std::collections::BTreeMap;

/// One step of the path to a value in the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PathStep {
    /// A named field (or map key).
    Field(String),
    /// An item of a list or tuple.
    Item(usize),
}

/// An error of meaning in a scene, with the path of the offending value
/// (`elements[3].b`); [`SceneError`](super::SceneError) adds the position.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildError {
    /// Where the offending value is.
    pub path: Vec<PathStep>,
    /// What is wrong.
    pub message: String,
    /// What was expected.
    pub expected: Option<String>,
}

impl BuildError {
    pub(super) fn new(
        path: Vec<PathStep>,
        message: impl Into<String>,
        expected: impl Into<String>,
    ) -> Self {
        Self {
            path,
            message: message.into(),
            expected: Some(expected.into()),
        }
    }

    /// The path as text, `elements[3].b`.
    pub fn path_string(&self) -> String {
        let mut s = String::new();
        for step in &self.path {
            match step {
                PathStep::Field(f) if s.is_empty() => s.push_str(f),
                PathStep::Field(f) => {
                    s.push('.');
                    s.push_str(f);
                }
                PathStep::Item(i) => s.push_str(&format!("[{i}]")),
            }
        }
        s
    }
}

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path_string(), self.message)?;
        if let Some(e) = &self.expected {
            write!(f, " (expected {e})")?;
        }
        Ok(())
    }
}

pub(super) fn field(name: &str) -> PathStep {
    PathStep::Field(name.to_string())
}

fn v3(v: &V3) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}

/// Turn a runtime error about element `k` into a located error: find the
/// field of the element that holds the offending value.
fn locate(k: usize, element: &Element, err: &SimError) -> BuildError {
    let mut path = vec![field("elements"), PathStep::Item(k)];
    let (message, expected): (String, String) = match err {
        SimError::InvalidMass { mass, .. } => {
            path.push(field("mass"));
            (
                format!("invalid mass {mass}"),
                "a positive, finite mass (kg)".into(),
            )
        }
        SimError::NonFiniteState {
            quantity, value, ..
        } => {
            let position = *quantity == "position";
            match element {
                // A controller's kinematics at t = 0.
                Element::Fixed { .. } => path.push(field("at")),
                Element::Motor { .. } => {
                    path.push(field(if position { "center" } else { "omega" }))
                }
                _ => {
                    path.push(field(if position { "x" } else { "v" }));
                    if let Some(i) = value.iter().position(|c| !c.is_finite()) {
                        path.push(PathStep::Item(i));
                    }
                }
            }
            (
                format!("{quantity} {value:?} is not finite"),
                "finite numbers".into(),
            )
        }
        SimError::InvalidParameter {
            owner,
            parameter,
            expected,
            value,
        } => {
            let name = match *parameter {
                "rest length" => "rest",
                "position" => "at",
                "axes e1, e2" => "normal",
                p => p,
            };
            match element {
                Element::Plane { .. } if matches!(name, "k_f" | "mu_s" | "mu_k") => {
                    path.push(field("friction"));
                    path.push(field(name));
                }
                Element::Constraint { params, .. } => {
                    if params.contains_key(name) {
                        path.push(field("params"));
                        path.push(field(name));
                    } else if name == "ks" || name == "kd" {
                        path.push(field(name));
                    }
                }
                _ => path.push(field(name)),
            }
            (
                format!("{owner}: {parameter} = {value} is out of range"),
                (*expected).to_string(),
            )
        }
        SimError::InvalidPlaneNormal { normal } => {
            path.push(field("normal"));
            (
                format!("plane normal {normal:?} defines no plane"),
                "a finite, non-zero normal".into(),
            )
        }
        other => (other.to_string(), "a valid value".into()),
    };
    BuildError::new(path, message, expected)
}

pub(super) fn check_index(
    k: usize,
    sub: &[PathStep],
    index: usize,
    count: usize,
) -> Result<(), BuildError> {
    if index < count {
        return Ok(());
    }
    let mut path = vec![field("elements"), PathStep::Item(k)];
    path.extend_from_slice(sub);
    Err(BuildError::new(
        path,
        format!("particle index {index} is out of range"),
        format!(
            "an index below {count} (the scene has {count} particles, numbered in file order from 0)"
        ),
    ))
}

/// Check that the mass of the particle of element `k` has a finite
/// inverse: the runtime stores `1/m`, and a subnormal mass (below about
/// `5.6e-309` kg) makes it infinite.
fn check_inverse_mass(k: usize, mass: f64) -> Result<(), BuildError> {
    if !(mass > 0.0 && mass.is_finite()) || (1.0 / mass).is_finite() {
        // Non-positive and non-finite masses are the runtime's to refuse.
        return Ok(());
    }
    Err(BuildError::new(
        vec![field("elements"), PathStep::Item(k), field("mass")],
        format!("invalid mass {mass:?}: its inverse 1/m is not finite"),
        "a positive, finite mass (kg) whose inverse is finite (above 5.6e-309 kg)",
    ))
}

/// Check that a `Fixed` or `Motor` element `k` controls a particle that no
/// earlier element controls; `controller_of` maps each controlled particle
/// to the element that controls it.
fn check_controller(
    k: usize,
    e: &Element,
    n: usize,
    controller_of: &mut BTreeMap<usize, (usize, &'static str)>,
) -> Result<(), BuildError> {
    let (Element::Fixed { particle, .. } | Element::Motor { particle, .. }) = e else {
        return Ok(());
    };
    check_index(k, &[field("particle")], *particle, n)?;
    match controller_of.insert(*particle, (k, e.kind())) {
        None => Ok(()),
        Some((first, kind)) => Err(BuildError::new(
            vec![field("elements"), PathStep::Item(k), field("particle")],
            format!("particle {particle} is already controlled by the {kind} of elements[{first}]"),
            "at most one controller, Fixed or Motor, per particle",
        )),
    }
}

/// Check that the circle of the motor of element `k` stays in the finite
/// range: every coordinate `|cᵢ| + R` and the speed `R |ω|` finite (the
/// axes are unit vectors, so these bound `x(t)` and `v(t)` at every `t`).
/// Non-finite values themselves are the runtime's to refuse.
fn check_motor_range(k: usize, center: &V3, radius: f64, omega: f64) -> Result<(), BuildError> {
    let given_finite =
        center.iter().all(|c| c.is_finite()) && radius.is_finite() && omega.is_finite();
    let reach_finite = center.iter().all(|c| (c.abs() + radius.abs()).is_finite());
    let speed_finite = (radius * omega).is_finite();
    if !given_finite || (reach_finite && speed_finite) {
        return Ok(());
    }
    let (name, message) = if reach_finite {
        (
            "omega",
            format!("the motor's speed R·ω = {radius:e} · {omega:e} overflows"),
        )
    } else {
        ("radius", format!("the motor's circle (centre {center:?}, radius {radius:e}) reaches beyond the finite range"))
    };
    Err(BuildError::new(
        vec![field("elements"), PathStep::Item(k), field(name)],
        message,
        "a circle whose points and speed are finite numbers",
    ))
}

/// Check that the particles of a force are distinct: `indices` as
/// (path below element `k`, index), an error on the second occurrence.
fn check_distinct(
    k: usize,
    owner: &str,
    indices: &[(Vec<PathStep>, usize)],
) -> Result<(), BuildError> {
    for (j, (sub, p)) in indices.iter().enumerate() {
        if indices[..j].iter().any(|(_, q)| q == p) {
            let mut path = vec![field("elements"), PathStep::Item(k)];
            path.extend_from_slice(sub);
            return Err(BuildError::new(
                path,
                format!("particle {p} is listed twice in this {owner}"),
                "distinct particles, each listed once",
            ));
        }
    }
    Ok(())
}

/// The smallest relative tolerance of adaptive methods, `10 ε`
/// (exclusive): below it no step can meet the tolerance in floating point,
/// the bound Hairer's DOPRI5 and DOP853 enforce.
pub const RTOL_MIN: f64 = 10.0 * f64::EPSILON;

/// Check the scene's settings (duration, integrator) that need no system.
fn check_settings(scene: &Scene) -> Result<(), BuildError> {
    if !(scene.duration.is_finite() && scene.duration > 0.0) {
        return Err(BuildError::new(
            vec![field("duration")],
            format!("invalid duration {}", scene.duration),
            "a positive, finite time (s)",
        ));
    }
    let s = &scene.integrator;
    if crate::integrator_names().all(|n| n != s.name) {
        return Err(BuildError::new(
            vec![field("integrator"), field("name")],
            format!("unknown integrator `{}`", s.name),
            format!(
                "one of {}",
                crate::integrator_names().collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    if !(s.dt.is_finite() && s.dt > 0.0) {
        return Err(BuildError::new(
            vec![field("integrator"), field("dt")],
            format!("invalid step {}", s.dt),
            "a positive, finite step (s)",
        ));
    }
    for (name, value) in [("rtol", s.rtol), ("atol", s.atol)] {
        if let Some(v) = value {
            let ok = v.is_finite()
                && if name == "rtol" {
                    v > RTOL_MIN && v < 1.0
                } else {
                    v >= 0.0
                };
            if !ok {
                return Err(BuildError::new(
                    vec![field("integrator"), field(name)],
                    format!("invalid tolerance {name} = {v:?}"),
                    if name == "rtol" {
                        "a relative tolerance in (2.2e-15, 1): above ten units of round-off"
                    } else {
                        "an absolute tolerance ≥ 0"
                    },
                ));
            }
        }
    }
    Ok(())
}

impl Scene {
    /// The particle system this scene describes, or the first problem in it
    /// (constraints by name from [`Registry::global`](constraints::Registry::global)).
    pub fn build(&self) -> Result<ParticleSystem, BuildError> {
        self.build_with(&constraints::Registry::global())
    }

    /// [`build`](Self::build) with the constraints of `registry`.
    pub fn build_with(
        &self,
        registry: &constraints::Registry,
    ) -> Result<ParticleSystem, BuildError> {
        check_settings(self)?;
        let mut sys = ParticleSystem::new();
        for (k, e) in self.elements.iter().enumerate() {
            if let Element::Particle { mass, x, v } = e {
                check_inverse_mass(k, *mass)?;
                sys.add_particle(*mass, v3(x), v3(v))
                    .map_err(|err| locate(k, e, &err))?;
            }
        }
        let n = sys.len();
        // The element that controls each particle, for the check that
        // none has two controllers.
        let mut controller_of = BTreeMap::new();
        for (k, e) in self.elements.iter().enumerate() {
            check_controller(k, e, n, &mut controller_of)?;
            self.add_element(&mut sys, k, e, n, registry)
                .map_err(|err| match err {
                    Added::Sim(err) => locate(k, e, &err),
                    Added::Located(b) => b,
                })?;
        }
        Ok(sys)
    }

    fn add_element(
        &self,
        sys: &mut ParticleSystem,
        k: usize,
        e: &Element,
        n: usize,
        registry: &constraints::Registry,
    ) -> Result<(), Added> {
        match e {
            Element::Particle { .. } => {}
            Element::Fixed { particle, at } => {
                check_index(k, &[field("particle")], *particle, n)?;
                match at {
                    Some(at) => sys.control(*particle, Fixed::new(v3(at)))?,
                    None => sys.fix(*particle)?,
                }
            }
            Element::Motor {
                particle,
                center,
                radius,
                omega,
                phase,
                normal,
            } => {
                check_index(k, &[field("particle")], *particle, n)?;
                check_motor_range(k, center, *radius, *omega)?;
                let motor = CircleMotor::in_plane(v3(center), v3(normal), *radius, *omega, *phase)
                    .ok_or(SimError::InvalidPlaneNormal { normal: *normal })?;
                sys.control(*particle, motor)?;
            }
            Element::Spring { a, b, ks, kd, rest } => {
                check_index(k, &[field("a")], *a, n)?;
                check_index(k, &[field("b")], *b, n)?;
                check_distinct(
                    k,
                    "spring",
                    &[(vec![field("a")], *a), (vec![field("b")], *b)],
                )?;
                let x = sys.positions();
                let rest = rest.unwrap_or_else(|| (x[*a] - x[*b]).norm());
                sys.add_force(DampedSpring::new(*a, *b, rest, *ks, *kd))?;
            }
            Element::Constraint {
                name,
                particles,
                params,
                ks,
                kd,
            } => {
                let here = |sub: Vec<PathStep>| {
                    let mut p = vec![field("elements"), PathStep::Item(k)];
                    p.extend(sub);
                    p
                };
                let kind = registry.get(name).ok_or_else(|| {
                    BuildError::new(
                        here(vec![field("name")]),
                        format!("unknown constraint `{name}`"),
                        format!("one of {}", registry.names().join(", ")),
                    )
                })?;
                if particles.len() != kind.particles {
                    return Err(BuildError::new(
                        here(vec![field("particles")]),
                        format!(
                            "`{name}` takes {} particles, got {}",
                            kind.particles,
                            particles.len()
                        ),
                        format!("a list of {} particle indices", kind.particles),
                    )
                    .into());
                }
                let mut listed = Vec::with_capacity(particles.len());
                for (j, &p) in particles.iter().enumerate() {
                    let sub = vec![field("particles"), PathStep::Item(j)];
                    check_index(k, &sub, p, n)?;
                    listed.push((sub, p));
                }
                if let Some(unknown) = params
                    .keys()
                    .find(|p| !kind.parameters.contains(&p.as_str()))
                {
                    return Err(BuildError::new(
                        here(vec![field("params"), field(unknown)]),
                        format!("`{name}` has no parameter `{unknown}`"),
                        format!("parameters {}", kind.parameters.join(", ")),
                    )
                    .into());
                }
                let mut values = Vec::with_capacity(kind.parameters.len());
                for p in kind.parameters {
                    match params.get(*p) {
                        Some(v) => values.push(*v),
                        None if kind.rest == Some(*p) => values.push(0.0),
                        None => {
                            return Err(BuildError::new(
                                here(vec![field("params")]),
                                format!("`{name}` needs parameter `{p}`"),
                                format!("params with {}", kind.parameters.join(", ")),
                            )
                            .into())
                        }
                    }
                }
                check_distinct(k, &format!("`{name}` constraint"), &listed)?;
                if let Some(rest) = kind.rest.filter(|r| !params.contains_key(*r)) {
                    let i = kind.parameters.iter().position(|p| *p == rest).unwrap_or(0);
                    values[i] = kind
                        .rest_value(particles, &values, sys.positions())
                        .unwrap_or(0.0);
                }
                kind.add(sys, particles, &values, *ks, *kd)?;
            }
            Element::Plane {
                point,
                normal,
                restitution,
                friction,
            } => {
                let friction = match *friction {
                    FrictionModel::None => Friction::None,
                    FrictionModel::Linear { k_f } => Friction::Linear { k_f },
                    FrictionModel::NonSlip => Friction::NonSlip,
                    FrictionModel::Coulomb { mu_s, mu_k } => Friction::Coulomb { mu_s, mu_k },
                };
                let plane = PlaneCollider::new(v3(point), v3(normal), *restitution)?
                    .with_friction(friction)?;
                sys.add_plane(plane);
            }
            Element::Pair { laws, on, damping } => {
                super::pair::add(sys, k, laws, on, *damping, n)?;
            }
            Element::Gravity { g } => {
                sys.add_force(Gravity::new(v3(g)))?;
            }
            Element::Drag { k: c } => {
                sys.add_force(Drag::new(*c))?;
            }
        }
        Ok(())
    }
}

/// An element's error: from the runtime (to be located) or already located.
enum Added {
    Sim(SimError),
    Located(BuildError),
}

impl From<SimError> for Added {
    fn from(e: SimError) -> Self {
        Added::Sim(e)
    }
}

impl From<BuildError> for Added {
    fn from(e: BuildError) -> Self {
        Added::Located(e)
    }
}
