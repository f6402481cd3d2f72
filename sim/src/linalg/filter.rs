//! The constraint filter of Baraff & Witkin (1998, §5.3, "modified
//! conjugate gradient").
//!
//! A particle constrained in some directions gets a projection `Sᵢ` onto
//! the directions it is free in, and a prescribed change `zᵢ` in the
//! others (`Sᵢ zᵢ = 0`):
//!
//! ```text
//! free:           Sᵢ = I              (3 degrees of freedom)
//! fixed/motor:    Sᵢ = 0              (Δvᵢ = zᵢ, prescribed)
//! along a plane:  Sᵢ = I − n nᵀ       (1 direction prescribed)
//! along a line:   Sᵢ = d dᵀ           (2 directions prescribed)
//! ```
//!
//! The solve of `A Δv = b` then finds `Δv` with `(I − S) Δv = z` and
//! `S (A Δv − b) = 0`: the equations of a constrained particle's
//! prescribed directions are dropped, not enforced by huge masses, so the
//! system's conditioning is that of the free part alone and the prescribed
//! part is met exactly.

use crate::Vec3;
use nalgebra::Matrix3;

/// The filter of one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// No constraint: `S = I`.
    Free,
    /// Every direction prescribed: `S = 0` (fixed particles and motors).
    Fixed,
    /// A general symmetric projection `S` (`S² = S`), for partial
    /// constraints.
    Partial(Matrix3<f64>),
}

impl Projection {
    /// Free except along the unit normal `n`: `S = I − n nᵀ`.
    pub fn in_plane(n: &Vec3) -> Self {
        let n = n.normalize();
        Self::Partial(Matrix3::identity() - n * n.transpose())
    }

    /// Free only along the unit direction `d`: `S = d dᵀ`.
    pub fn along_line(d: &Vec3) -> Self {
        let d = d.normalize();
        Self::Partial(d * d.transpose())
    }

    /// `S v`.
    #[inline]
    pub fn apply(&self, v: &Vec3) -> Vec3 {
        match self {
            Self::Free => *v,
            Self::Fixed => Vec3::zeros(),
            Self::Partial(s) => s * v,
        }
    }

    /// The matrix `S`.
    pub fn matrix(&self) -> Matrix3<f64> {
        match self {
            Self::Free => Matrix3::identity(),
            Self::Fixed => Matrix3::zeros(),
            Self::Partial(s) => *s,
        }
    }
}

/// The filter of a whole system: a [`Projection`] per particle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Filter {
    projections: Vec<Projection>,
    constrained: usize,
}

impl Filter {
    /// `n` free particles.
    pub fn free(n: usize) -> Self {
        Self {
            projections: vec![Projection::Free; n],
            constrained: 0,
        }
    }

    /// Reset to `n` free particles (reusing the storage).
    pub fn reset(&mut self, n: usize) {
        self.projections.clear();
        self.projections.resize(n, Projection::Free);
        self.constrained = 0;
    }

    /// Constrain particle `i`.
    pub fn set(&mut self, i: usize, p: Projection) {
        let was = self.projections[i] != Projection::Free;
        let is = p != Projection::Free;
        self.constrained = self.constrained + usize::from(is) - usize::from(was);
        self.projections[i] = p;
    }

    /// The projection of particle `i`.
    pub fn get(&self, i: usize) -> &Projection {
        &self.projections[i]
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.projections.len()
    }

    /// True for a filter of no particle.
    pub fn is_empty(&self) -> bool {
        self.projections.is_empty()
    }

    /// `v ← S v` for every particle.
    #[inline]
    pub fn apply(&self, v: &mut [Vec3]) {
        if self.constrained == 0 {
            return;
        }
        for (vi, p) in v.iter_mut().zip(&self.projections) {
            *vi = p.apply(vi);
        }
    }

    /// The dense `3n × 3n` matrix `S` (for tests).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        let n = self.len();
        let mut d = nalgebra::DMatrix::zeros(3 * n, 3 * n);
        for (i, p) in self.projections.iter().enumerate() {
            d.fixed_view_mut::<3, 3>(3 * i, 3 * i)
                .copy_from(&p.matrix());
        }
        d
    }
}
