//! The scene-file model: what a `.ron` scene file holds, as serde types.
//!
//! A scene is a list of [`Element`]s read in order — particles get the index
//! of their position among the `Particle` elements (0, 1, 2, …), and every
//! other element refers to particles by that index — plus the integrator
//! settings and the duration of a run. Each variant maps to one runtime
//! object (see [`build`](super::build)); nothing is added that the file does
//! not ask for, so a loaded scene holds only the force groups, colliders
//! and passes it uses.
//!
//! ```ron
//! Scene(
//!     name: "pendulum",
//!     duration: 2.0,
//!     integrator: (name: "rk4", dt: 0.001),
//!     elements: [
//!         Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),
//!         Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),
//!         Fixed(particle: 0),
//!         Constraint(name: "distance", particles: [0, 1], ks: 1000.0, kd: 1.0),
//!         Gravity(g: (0.0, -9.81, 0.0)),
//!     ],
//! )
//! ```
//!
//! Vectors are RON tuples `(x, y, z)` in SI units (m, m/s, m/s²). Optional
//! fields may be left out; the defaults are stated on each field. One that
//! is given is written as its plain value — `rest: 1.0`, `at: (0.0, 1.0,
//! 0.0)`, `rtol: 1e-8` — or, equally, as `Some(1.0)`:
//!
//! ```ron
//! Spring(a: 0, b: 1, ks: 100.0, kd: 0.5, rest: 0.25),
//! Fixed(particle: 0, at: (0.0, 1.0, 0.0)),
//! ```

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A 3-vector in a scene file: `(x, y, z)`.
pub type V3 = [f64; 3];

fn zero() -> V3 {
    [0.0; 3]
}

fn is_zero(v: &V3) -> bool {
    *v == [0.0; 3]
}

fn z_axis() -> V3 {
    [0.0, 0.0, 1.0]
}

fn is_z_axis(v: &V3) -> bool {
    *v == [0.0, 0.0, 1.0]
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// A whole scene file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A short name, shown in reports (default: the file's stem).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    /// What the scene shows (free text).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Simulated time of a run (s), `> 0`.
    pub duration: f64,
    /// How to integrate the scene.
    pub integrator: IntegratorSettings,
    /// Particles, controllers, forces and colliders, in order.
    pub elements: Vec<Element>,
}

/// The integrator and its step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorSettings {
    /// A name from [`phasespace_sim::integrate::NAMES`] (`"rk4"`,
    /// `"symplectic-euler"`, `"dopri5"`, …).
    pub name: String,
    /// The step (s), `> 0`: every step for fixed-step methods, the output
    /// interval of adaptive ones (which take their own internal steps).
    pub dt: f64,
    /// Relative tolerance of adaptive methods (default 1e-6), in
    /// `(10 ε, 1)` with `ε` the machine epsilon (`10 ε ≈ 2.2e-15`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rtol: Option<f64>,
    /// Absolute tolerance of adaptive methods (default `rtol · 1e-3`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub atol: Option<f64>,
    /// How impacts with planes are resolved (default `Rollback`); unused
    /// without planes.
    #[serde(default, skip_serializing_if = "is_default")]
    pub collisions: CollisionPolicy,
}

/// The collision policy of a scene with planes (see
/// [`phasespace_sim::collide::Policy`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CollisionPolicy {
    /// Locate the instant of contact and roll the whole system back to it.
    #[default]
    Rollback,
    /// Move penetrating particles onto the plane (cheaper, `O(dt)` error).
    Displace,
}

/// One thing in a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Element {
    /// A particle; its index is its rank among the `Particle` elements.
    Particle {
        /// Mass (kg), `> 0`.
        mass: f64,
        /// Initial position (m).
        x: V3,
        /// Initial velocity (m/s), default `(0, 0, 0)`.
        #[serde(default = "zero", skip_serializing_if = "is_zero")]
        v: V3,
    },
    /// A controlled particle held in place (an anchor or pivot).
    Fixed {
        /// The particle's index.
        particle: usize,
        /// Where it is held (m); default: its initial position.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at: Option<V3>,
    },
    /// A controlled particle driven around a circle at constant angular
    /// speed (a motor): `x(t) = c + R (cos θ e₁ + sin θ e₂)`, `θ = θ₀ + ω t`.
    Motor {
        /// The particle's index.
        particle: usize,
        /// Centre of the circle (m).
        center: V3,
        /// Radius (m), `≥ 0`.
        radius: f64,
        /// Angular speed (rad/s).
        omega: f64,
        /// Phase `θ₀` at `t = 0` (rad), default 0.
        #[serde(default, skip_serializing_if = "is_default")]
        phase: f64,
        /// Normal of the circle's plane, default `(0, 0, 1)` (the x–y plane,
        /// `e₁ = x`, `e₂ = y`).
        #[serde(default = "z_axis", skip_serializing_if = "is_z_axis")]
        normal: V3,
    },
    /// A hand-written damped spring (reference eq. 1).
    Spring {
        /// First particle.
        a: usize,
        /// Second particle.
        b: usize,
        /// Stiffness (N/m), `≥ 0`.
        ks: f64,
        /// Damping (N·s/m), `≥ 0`.
        kd: f64,
        /// Rest length (m); default: the initial distance.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rest: Option<f64>,
    },
    /// A standard behaviour function made into a damped energy force
    /// (eq. 2), by name: see [`CONSTRAINTS`](super::constraints::CONSTRAINTS).
    Constraint {
        /// The behaviour function's name (`"distance"`, `"angle"`, …).
        name: String,
        /// Its particles, in the order of the function's arguments.
        particles: Vec<usize>,
        /// Parameter values by name. A constraint's rest parameter (`r`,
        /// `theta0`, `a0`, `v0`) defaults to its value at the initial
        /// positions.
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        params: BTreeMap<String, f64>,
        /// Generalised stiffness, `≥ 0`.
        ks: f64,
        /// Generalised damping, `≥ 0`.
        kd: f64,
    },
    /// A plane collider: particles bounce off it, rest and slide on it.
    Plane {
        /// A point on the plane (m).
        point: V3,
        /// The inward normal (any non-zero length).
        normal: V3,
        /// Coefficient of restitution, in `[0, 1]`.
        restitution: f64,
        /// The friction model, default `None`.
        #[serde(default, skip_serializing_if = "is_default")]
        friction: FrictionModel,
    },
    /// Pair interactions (reference §4.3): the laws act between every two
    /// particles (of `on`, or of the whole scene) closer than their
    /// cutoff, found on a spatial grid rebuilt at every evaluation
    /// ([`PairForce`](phasespace_sim::spatial::PairForce)). Forces are
    /// equal and opposite, so momentum is conserved.
    ///
    /// ```ron
    /// Pair(laws: [SoftRepulsion(stiffness: 20.0, radius: 0.01),
    ///             ShortRangeAttraction(strength: 4e-5, range: 0.015)], damping: 4e-3)
    /// ```
    Pair {
        /// The laws, summed over one grid whose cell is the largest
        /// cutoff: one or two.
        laws: Vec<PairLawModel>,
        /// The particles it acts among, each once; default (empty): all.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        on: Vec<usize>,
        /// Damping `c` along the line of centres (N·s/m), `≥ 0`: the force
        /// `−c (w·d) d/|d|²` on `a`, `w = v_a − v_b`, `d = x_a − x_b`.
        /// Default 0.
        #[serde(default, skip_serializing_if = "is_default")]
        damping: f64,
    },
    /// Uniform gravity `f = m g` on every particle.
    Gravity {
        /// Acceleration (m/s²), e.g. `(0, -9.81, 0)`.
        g: V3,
    },
    /// Viscous drag `f = −k v` on every particle.
    Drag {
        /// Coefficient (N·s/m), `≥ 0`.
        k: f64,
    },
}

/// A law of an [`Element::Pair`] (see [`phasespace_sim::spatial::laws`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum PairLawModel {
    /// Soft repulsion `U = k/2 (R − r)²` for `r < R` (elastic spheres of
    /// diameter `R`).
    SoftRepulsion {
        /// Stiffness `k` (N/m), `≥ 0`.
        stiffness: f64,
        /// Contact distance `R` (m), `> 0`, also the cutoff.
        radius: f64,
    },
    /// Lennard-Jones 12-6, shifted-force form (continuous at the cutoff).
    LennardJones {
        /// Well depth `ε` (J), `≥ 0`.
        epsilon: f64,
        /// Size `σ` (m), `> 0`.
        sigma: f64,
        /// Cutoff (m), `> 0` (`2.5 σ` is customary).
        cutoff: f64,
    },
    /// Short-range attraction (cohesion) `U = −ε (1 − r²/r_c²)²` for
    /// `r < r_c`.
    ShortRangeAttraction {
        /// Well depth `ε` (J), `≥ 0`.
        strength: f64,
        /// Range `r_c` (m), `> 0`, the cutoff.
        range: f64,
    },
    /// A two-particle behaviour function with scalar `C` (`"distance"`) as
    /// the damped force of eq. 2 between every pair within the cutoff.
    Constraint {
        /// The behaviour function's name.
        name: String,
        /// Its parameters by name (all of them: a pair has no initial
        /// configuration to take a rest value from), e.g. `{"r": 0.01}`.
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        params: BTreeMap<String, f64>,
        /// Stiffness `ks`, `≥ 0`.
        ks: f64,
        /// Damping `kd`, `≥ 0`.
        kd: f64,
        /// Interaction range (m), `> 0`.
        cutoff: f64,
        /// Act only while `C < 0` (with `distance`: keep pairs at least
        /// `r` apart, never pull them together). Default false.
        #[serde(default, skip_serializing_if = "is_default")]
        one_sided: bool,
    },
}

/// Friction of a [`Element::Plane`] (see [`phasespace_sim::collide::Friction`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum FrictionModel {
    /// Frictionless.
    #[default]
    None,
    /// The reference's linear friction `−k_f (−f·N) vₜ` (§7.3).
    Linear {
        /// Coefficient `k_f ≥ 0` (s/m).
        k_f: f64,
    },
    /// A non-slip surface: tangential velocity zeroed at contact.
    NonSlip,
    /// Coulomb friction, `0 ≤ mu_k ≤ mu_s`.
    Coulomb {
        /// Static coefficient.
        mu_s: f64,
        /// Kinetic coefficient.
        mu_k: f64,
    },
}

impl Element {
    /// The variant's name as written in a file (`"Particle"`, `"Spring"`, …).
    pub fn kind(&self) -> &'static str {
        match self {
            Element::Particle { .. } => "Particle",
            Element::Fixed { .. } => "Fixed",
            Element::Motor { .. } => "Motor",
            Element::Spring { .. } => "Spring",
            Element::Constraint { .. } => "Constraint",
            Element::Plane { .. } => "Plane",
            Element::Pair { .. } => "Pair",
            Element::Gravity { .. } => "Gravity",
            Element::Drag { .. } => "Drag",
        }
    }

    /// Pairs of particles to draw as lines: a spring's ends, consecutive
    /// particles of a constraint.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        match self {
            Element::Spring { a, b, .. } => vec![(*a, *b)],
            Element::Constraint { particles, .. } => {
                particles.windows(2).map(|w| (w[0], w[1])).collect()
            }
            _ => Vec::new(),
        }
    }
}

impl Scene {
    /// Number of `Particle` elements.
    pub fn particle_count(&self) -> usize {
        self.elements
            .iter()
            .filter(|e| matches!(e, Element::Particle { .. }))
            .count()
    }

    /// Every line to draw between particles.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        self.elements.iter().flat_map(Element::edges).collect()
    }
}
