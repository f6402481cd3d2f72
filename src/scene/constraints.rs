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

/// The constraint named `name`.
pub fn by_name(name: &str) -> Option<&'static ConstraintKind> {
    CONSTRAINTS.iter().find(|k| k.name == name)
}

/// The names, for "expected one of …" messages.
pub fn names() -> Vec<&'static str> {
    CONSTRAINTS.iter().map(|k| k.name).collect()
}
