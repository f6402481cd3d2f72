//! The standard behaviour functions a scene file names, in one table.
//!
//! Each entry is [`ConstraintKind::of`] the generated struct itself
//! (`Distance`, `Angle`, …, see `phasespace_sim::constraint`): its name,
//! parameter names, particle count `N` and `#[rest]` parameter come from
//! the type, and it builds the damped energy force of eq. 2,
//! `fᵢ = (−ks C − kd Ċ) ∂C/∂xᵢ`. A new standard constraint is one line here.
//!
//! The *rest parameter* (`#[rest]` in the behaviour function: `r` of
//! `distance`, `theta0` of `angle`, `a0` of `triangle_area`, `v0` of
//! `tetrahedron_volume`) may be left out of a file: it is then the value
//! that makes `C = 0` at the initial positions
//! ([`ConstraintKind::rest_value`]), so the constraint starts satisfied.

pub use phasespace_sim::constraint::ConstraintKind;
use phasespace_sim::constraint::{
    Angle, Coincidence, Distance, MovingPin, PointOnCircle, PointOnPlane, TetrahedronVolume,
    TriangleArea,
};

/// Every constraint a scene file can name.
pub const CONSTRAINTS: &[ConstraintKind] = &[
    ConstraintKind::of::<Distance, 2, 1>(),
    ConstraintKind::of::<Coincidence, 2, 3>(),
    ConstraintKind::of::<Angle, 3, 1>(),
    ConstraintKind::of::<TriangleArea, 3, 1>(),
    ConstraintKind::of::<TetrahedronVolume, 4, 1>(),
    ConstraintKind::of::<PointOnPlane, 1, 1>(),
    ConstraintKind::of::<PointOnCircle, 1, 3>(),
    ConstraintKind::of::<MovingPin, 1, 3>(),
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
                "constraint name `{name}` is taken (names in use: {})",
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
