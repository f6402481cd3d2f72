//! A constraint type with its particle count `N` and dimension `D` erased:
//! what a scene file, a registry or a command needs to know about a
//! behaviour function it only has by name.
//!
//! [`ConstraintKind::of`] reads everything from the type: its name
//! ([`Constraint::NAME`]), its parameter names ([`Constraint::PARAMETERS`]),
//! its rest parameter ([`Constraint::REST`]) and `N`; and it keeps two
//! functions monomorphised for the type, one that adds the damped energy
//! force of eq. 2, `fᵢ = (−ks C − kd Ċ) ∂C/∂xᵢ`, to a system and one that
//! evaluates `C₀` (the first component) at given positions.
//!
//! The rest value. A rest parameter `p` enters `C` as `C = g(x) + s·p` with
//! a nonzero constant slope `s = ∂C/∂p` ([`Constraint::REST_SLOPE`],
//! checked by `#[constraint]`), so `C = 0` at positions `x₀` for
//! `p = −g(x₀)/s = −C(x₀; p = 0)/s`.

use super::Constraint;
use crate::{EnergyForce, ParticleSystem, SimError, Vec3};

type AddFn = fn(&mut ParticleSystem, &[usize], &[f64], f64, f64) -> Result<(), SimError>;
type ValueFn = fn(&[usize], &[f64], &[Vec3]) -> Option<f64>;

/// A constraint type described without its const generic parameters: a
/// scene file's `Constraint(name: …, particles: […], params: {…})` is
/// built through one.
///
/// ```
/// use phasespace_sim::constraint::{ConstraintKind, Distance};
/// use phasespace_sim::{ParticleSystem, Vec3};
///
/// let kind = ConstraintKind::of::<Distance, 2, 1>();
/// assert_eq!((kind.name, kind.particles, kind.rest), ("distance", 2, Some("r")));
/// let x = [Vec3::zeros(), Vec3::new(3.0, 4.0, 0.0)];
/// assert_eq!(kind.rest_value(&[0, 1], &[0.0], &x), Some(5.0));
///
/// let mut sys = ParticleSystem::new();
/// sys.add_particle(1.0, x[0], Vec3::zeros())?;
/// sys.add_particle(1.0, x[1], Vec3::zeros())?;
/// kind.add(&mut sys, &[0, 1], &[5.0], 100.0, 1.0)?;
/// # Ok::<(), phasespace_sim::SimError>(())
/// ```
#[derive(Clone, Copy)]
pub struct ConstraintKind {
    /// The name used in files: the behaviour function's name.
    pub name: &'static str,
    /// Number of particles it takes (`N`).
    pub particles: usize,
    /// Its scalar parameters, in the function's order.
    pub parameters: &'static [&'static str],
    /// The parameter that defaults to the value at the initial positions
    /// (the function's `#[rest]` parameter).
    pub rest: Option<&'static str>,
    rest_slope: f64,
    add: AddFn,
    value: ValueFn,
}

impl std::fmt::Debug for ConstraintKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConstraintKind")
            .field("name", &self.name)
            .field("particles", &self.particles)
            .field("parameters", &self.parameters)
            .field("rest", &self.rest)
            .finish()
    }
}

impl ConstraintKind {
    /// The description of the constraint type `C` over `N` particles with
    /// `D` components.
    pub const fn of<C: Constraint<N, D>, const N: usize, const D: usize>() -> ConstraintKind {
        ConstraintKind {
            name: C::NAME,
            particles: N,
            parameters: C::PARAMETERS,
            rest: match C::REST {
                Some(i) => Some(C::PARAMETERS[i]),
                None => None,
            },
            rest_slope: C::REST_SLOPE,
            add: add::<C, N, D>,
            value: value::<C, N, D>,
        }
    }

    /// Add the energy force of this constraint over `particles` (`self.particles`
    /// of them) with `params` in the order of [`parameters`](Self::parameters).
    /// A wrong number of particles or parameters is an
    /// [`InvalidParameter`](SimError::InvalidParameter) error; indices out
    /// of range are refused by [`ParticleSystem::add_force`].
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

    /// The constraint's first component `C₀` at `x` (the positions of all
    /// particles, indexed by `particles`), at `t = 0`; `None` when the
    /// numbers of particles or parameters are wrong or an index is out of
    /// range.
    pub fn value(&self, particles: &[usize], params: &[f64], x: &[Vec3]) -> Option<f64> {
        (self.value)(particles, params, x)
    }

    /// The value of the rest parameter that makes `C = 0` at `x`
    /// (`−C(x; p = 0)/s`, see the [module docs](self)); `None` without a
    /// rest parameter or when [`value`](Self::value) is `None`. The entry
    /// of `params` at the rest parameter is ignored.
    pub fn rest_value(&self, particles: &[usize], params: &[f64], x: &[Vec3]) -> Option<f64> {
        let rest = self.rest?;
        let i = self.parameters.iter().position(|p| *p == rest)?;
        let mut zeroed = params.to_vec();
        *zeroed.get_mut(i)? = 0.0;
        Some(-self.value(particles, &zeroed, x)? / self.rest_slope)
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
    let mut xs = [Vec3::zeros(); N];
    for (slot, &i) in xs.iter_mut().zip(&p) {
        *slot = *x.get(i)?;
    }
    Some(c.value(&xs, 0.0)[0])
}

/// A constraint type that can describe itself without its const generic
/// parameters, so that generic code takes it as `C: ConstraintType`
/// without naming `N` and `D`. `#[constraint]` implements it for every
/// struct it generates, as `ConstraintKind::of::<Self, N, D>()`.
///
/// ```
/// use phasespace_sim::constraint::{ConstraintKind, ConstraintType, Distance, TriangleArea};
///
/// fn describe<C: ConstraintType>() -> String {
///     let k: ConstraintKind = C::kind();
///     format!("{}/{}", k.name, k.particles)
/// }
/// assert_eq!(describe::<Distance>(), "distance/2");
/// assert_eq!(describe::<TriangleArea>(), "triangle_area/3");
/// ```
pub trait ConstraintType {
    /// This type's description.
    fn kind() -> ConstraintKind;
}
