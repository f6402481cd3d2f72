//! Flat views of the structure-of-arrays storage.
//!
//! A `[Vec3]` is laid out as `[x₀, y₀, z₀, x₁, …]` (nalgebra's `Vector3` is
//! `#[repr(C)]` over `[f64; 3]`), so it can be read as `3n` numbers without
//! copying; hot loops (spring kernels, finiteness checks) work on that view,
//! where the compiler can vectorise them.

use crate::Vec3;

/// The `3n` coordinates of `n` vectors.
#[inline]
pub(crate) fn flat(v: &[Vec3]) -> &[f64] {
    bytemuck::cast_slice(v)
}

/// The `3n` coordinates of `n` vectors, mutable.
#[inline]
pub(crate) fn flat_mut(v: &mut [Vec3]) -> &mut [f64] {
    bytemuck::cast_slice_mut(v)
}

/// Whether every number is finite, without branches in the loop: `x · 0`
/// is `0` for finite `x` and NaN otherwise, and NaN survives any sum. Eight
/// independent partial sums let the loop vectorise.
#[inline]
pub(crate) fn all_finite(xs: &[f64]) -> bool {
    let mut acc = [0.0f64; 8];
    let chunks = xs.chunks_exact(8);
    let tail = chunks.remainder();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += x * 0.0;
        }
    }
    let tail: f64 = tail.iter().map(|x| x * 0.0).sum();
    acc.iter().sum::<f64>() + tail == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_finds_a_nan_or_infinity_anywhere() {
        for n in [0, 1, 7, 8, 9, 31] {
            let xs = vec![1.5; n];
            assert!(all_finite(&xs));
            for i in 0..n {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut ys = xs.clone();
                    ys[i] = bad;
                    assert!(!all_finite(&ys), "n = {n}, i = {i}, {bad}");
                }
            }
        }
    }

    #[test]
    fn the_flat_view_is_the_coordinates_in_order() {
        let v = [Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)];
        assert_eq!(flat(&v), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }
}
