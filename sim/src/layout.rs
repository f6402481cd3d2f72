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

/// Offsets (bytes, modulo 4096) at which successive [`PageVec`]s start;
/// multiples of 64 so that every buffer starts on a cache line.
const PAGE_SLOTS: [usize; 5] = [0, 832, 1664, 2496, 3328];

/// Counter handing out [`PAGE_SLOTS`] round robin.
static NEXT_SLOT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// A growable `[Vec3]` buffer whose first element sits at a chosen offset
/// within a 4 KiB page, one of five offsets handed out in turn.
///
/// The system's per-particle arrays (`x, v, f` and the stage buffers) are
/// read and written in the same pass; allocated alike they all start at
/// the same offset within a page, and a load whose address equals that of
/// an earlier, still pending store in its low 12 bits waits for it (4K
/// aliasing). Buffers created one after the other get distinct offsets
/// 832 bytes apart and start on a cache line. The storage is a
/// `Vec<Vec3>` with up to 4 KiB of padding in front; the buffer derefs to
/// the slice of its elements.
#[derive(Debug)]
pub(crate) struct PageVec {
    buf: Vec<Vec3>,
    /// Padding elements in front of the first element.
    off: usize,
    /// Target offset of the first element within a page (bytes).
    slot: usize,
}

impl PageVec {
    /// An empty buffer with the next page offset.
    pub(crate) fn new() -> Self {
        let k = NEXT_SLOT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Self {
            buf: Vec::new(),
            off: 0,
            slot: PAGE_SLOTS[k % PAGE_SLOTS.len()],
        }
    }

    /// Copy `src` to a new allocation with room for `cap` elements, the
    /// first at the buffer's page offset.
    fn regrow(&mut self, src: &[Vec3], cap: usize) {
        // 24-byte elements reach every multiple of 8 modulo 4096 within
        // 4096 / 8 = 512 steps (gcd(24, 4096) = 8; the allocation is
        // 8-aligned).
        const PAD: usize = 4096 / 8;
        let mut buf: Vec<Vec3> = Vec::with_capacity(cap + PAD);
        let base = buf.as_ptr() as usize;
        let off = (0..PAD)
            .find(|k| (base + 24 * k) % 4096 == self.slot)
            .unwrap_or(0);
        buf.resize(off, Vec3::zeros());
        buf.extend_from_slice(src);
        self.buf = buf;
        self.off = off;
    }

    /// Append `x`.
    pub(crate) fn push(&mut self, x: Vec3) {
        if self.buf.len() == self.buf.capacity() {
            let cap = (2 * self.len()).max(16);
            let old = std::mem::take(&mut self.buf);
            self.regrow(&old[self.off..], cap);
        }
        self.buf.push(x);
    }
}

impl Default for PageVec {
    fn default() -> Self {
        Self::new()
    }
}

impl Clone for PageVec {
    fn clone(&self) -> Self {
        let mut c = Self::new();
        c.regrow(self, self.len());
        c
    }
}

impl std::ops::Deref for PageVec {
    type Target = [Vec3];
    fn deref(&self) -> &[Vec3] {
        &self.buf[self.off..]
    }
}

impl std::ops::DerefMut for PageVec {
    fn deref_mut(&mut self) -> &mut [Vec3] {
        &mut self.buf[self.off..]
    }
}

impl<'a> IntoIterator for &'a PageVec {
    type Item = &'a Vec3;
    type IntoIter = std::slice::Iter<'a, Vec3>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<'a> IntoIterator for &'a mut PageVec {
    type Item = &'a mut Vec3;
    type IntoIter = std::slice::IterMut<'a, Vec3>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter_mut()
    }
}

/// AVX-512 building blocks for passes over `[Vec3]` storage, eight vectors
/// (24 numbers, three registers) at a time.
///
/// Eight consecutive vectors fill three registers
/// `r₀ = [x₀ y₀ z₀ x₁ y₁ z₁ x₂ y₂]`, `r₁ = [z₂ x₃ … x₅]`,
/// `r₂ = [y₅ z₅ … z₇]`; [`load_soa8`](avx512::load_soa8) turns them into
/// `[x₀…x₇]`, `[y₀…y₇]`, `[z₀…z₇]` with two two-source permutations per
/// coordinate, [`interleave8`](avx512::interleave8) does the inverse, and
/// [`expand3`](avx512::expand3) repeats eight per-vector numbers (masses,
/// inverse masses) three times each so that they line up with `r₀, r₁, r₂`.
/// Callers must have checked that the CPU has AVX-512F.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512 {
    use std::arch::x86_64::*;

    /// Lane indices, lane 0 first.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn idx(i: [i64; 8]) -> __m512i {
        _mm512_set_epi64(i[7], i[6], i[5], i[4], i[3], i[2], i[1], i[0])
    }

    /// `[x, y, z]` of the 8 vectors stored from `p` (24 numbers).
    ///
    /// # Safety
    /// AVX-512F, and `p` valid for reading 24 numbers.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(crate) unsafe fn load_soa8(p: *const f64) -> [__m512d; 3] {
        // SAFETY: the caller guarantees 24 readable numbers.
        let (r0, r1, r2) = unsafe {
            (
                _mm512_loadu_pd(p),
                _mm512_loadu_pd(p.add(8)),
                _mm512_loadu_pd(p.add(16)),
            )
        };
        // Coordinate c of vector k sits at 3k + c of r₀r₁r₂; gather the
        // first five or six from r₀r₁ (indices 0..16), the rest from r₂.
        let x = _mm512_permutex2var_pd(r0, idx([0, 3, 6, 9, 12, 15, 0, 0]), r1);
        let x = _mm512_permutex2var_pd(x, idx([0, 1, 2, 3, 4, 5, 10, 13]), r2);
        let y = _mm512_permutex2var_pd(r0, idx([1, 4, 7, 10, 13, 0, 0, 0]), r1);
        let y = _mm512_permutex2var_pd(y, idx([0, 1, 2, 3, 4, 8, 11, 14]), r2);
        let z = _mm512_permutex2var_pd(r0, idx([2, 5, 8, 11, 14, 0, 0, 0]), r1);
        let z = _mm512_permutex2var_pd(z, idx([0, 1, 2, 3, 4, 9, 12, 15]), r2);
        [x, y, z]
    }

    /// The three registers `r₀, r₁, r₂` holding the 8 vectors `[x, y, z]`
    /// in storage order.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(crate) fn interleave8([x, y, z]: [__m512d; 3]) -> [__m512d; 3] {
        // r₀ = x₀ y₀ z₀ x₁ y₁ z₁ x₂ y₂: x and y first (indices 8.. are y),
        // then z (indices 8.. are z) into the remaining lanes.
        let r0 = _mm512_permutex2var_pd(x, idx([0, 8, 0, 1, 9, 0, 2, 10]), y);
        let r0 = _mm512_permutex2var_pd(r0, idx([0, 1, 8, 3, 4, 9, 6, 7]), z);
        // r₁ = z₂ x₃ y₃ z₃ x₄ y₄ z₄ x₅
        let r1 = _mm512_permutex2var_pd(x, idx([0, 3, 11, 0, 4, 12, 0, 5]), y);
        let r1 = _mm512_permutex2var_pd(r1, idx([10, 1, 2, 11, 4, 5, 12, 7]), z);
        // r₂ = y₅ z₅ x₆ y₆ z₆ x₇ y₇ z₇
        let r2 = _mm512_permutex2var_pd(x, idx([13, 0, 6, 14, 0, 7, 15, 0]), y);
        let r2 = _mm512_permutex2var_pd(r2, idx([0, 13, 2, 3, 14, 5, 6, 15]), z);
        [r0, r1, r2]
    }

    /// Eight per-vector numbers `w₀…w₇`, each repeated three times, as
    /// three registers aligned with the storage of 8 vectors.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(crate) fn expand3(w: __m512d) -> [__m512d; 3] {
        [
            _mm512_permutexvar_pd(idx([0, 0, 0, 1, 1, 1, 2, 2]), w),
            _mm512_permutexvar_pd(idx([2, 3, 3, 3, 4, 4, 4, 5]), w),
            _mm512_permutexvar_pd(idx([5, 5, 6, 6, 6, 7, 7, 7]), w),
        ]
    }

    /// Whether the CPU has AVX-512F (cached by the standard library).
    #[inline]
    pub(crate) fn available() -> bool {
        std::arch::is_x86_feature_detected!("avx512f")
    }
}

/// The same conversions for AVX2, four vectors (12 numbers, three
/// registers) at a time.
///
/// Four consecutive vectors fill `r₀ = [x₀ y₀ z₀ x₁]`, `r₁ = [y₁ z₁ x₂ y₂]`,
/// `r₂ = [z₂ x₃ y₃ z₃]`; [`load_soa4`](avx2::load_soa4) first pairs the
/// 128-bit halves, `t₀ = [x₀ y₀ | x₂ y₂]`, `t₁ = [z₀ x₁ | z₂ x₃]`,
/// `t₂ = [y₁ z₁ | y₃ z₃]` (two blends and a cross-half permutation), then
/// takes each coordinate with one in-half shuffle of two of them;
/// [`interleave4`](avx2::interleave4) runs the same steps backwards, and
/// [`expand3`](avx2::expand3) repeats four per-vector numbers three times
/// each. Callers must have checked [`avx2::available`].
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use std::arch::x86_64::*;

    /// `[x, y, z]` of the 4 vectors stored from `p` (12 numbers).
    ///
    /// # Safety
    /// AVX2, and `p` valid for reading 12 numbers.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) unsafe fn load_soa4(p: *const f64) -> [__m256d; 3] {
        // SAFETY: the caller guarantees 12 readable numbers.
        let (r0, r1, r2) = unsafe {
            (
                _mm256_loadu_pd(p),
                _mm256_loadu_pd(p.add(4)),
                _mm256_loadu_pd(p.add(8)),
            )
        };
        let t0 = _mm256_blend_pd::<0b1100>(r0, r1);
        let t1 = _mm256_permute2f128_pd::<0x21>(r0, r2);
        let t2 = _mm256_blend_pd::<0b1100>(r1, r2);
        [
            _mm256_shuffle_pd::<0b1010>(t0, t1),
            _mm256_shuffle_pd::<0b0101>(t0, t2),
            _mm256_shuffle_pd::<0b1010>(t1, t2),
        ]
    }

    /// The three registers `r₀, r₁, r₂` holding the 4 vectors `[x, y, z]`
    /// in storage order.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn interleave4([x, y, z]: [__m256d; 3]) -> [__m256d; 3] {
        let t0 = _mm256_shuffle_pd::<0b0000>(x, y);
        let t1 = _mm256_shuffle_pd::<0b1010>(z, x);
        let t2 = _mm256_shuffle_pd::<0b1111>(y, z);
        [
            _mm256_permute2f128_pd::<0x20>(t0, t1),
            _mm256_blend_pd::<0b1100>(t2, t0),
            _mm256_permute2f128_pd::<0x31>(t1, t2),
        ]
    }

    /// Four per-vector numbers `w₀…w₃`, each repeated three times, as
    /// three registers aligned with the storage of 4 vectors.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn expand3(w: __m256d) -> [__m256d; 3] {
        [
            _mm256_permute4x64_pd::<0b01_00_00_00>(w),
            _mm256_permute4x64_pd::<0b10_10_01_01>(w),
            _mm256_permute4x64_pd::<0b11_11_11_10>(w),
        ]
    }

    /// Whether the CPU has AVX2 and FMA (cached by the standard library).
    #[inline]
    pub(crate) fn available() -> bool {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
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

    /// The permutations against the plain definition: transposing 8
    /// vectors and back is the identity, each coordinate lands in its
    /// register, and `expand3` repeats each number three times.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx512_transpositions_match_the_storage_order() {
        use std::arch::x86_64::*;
        if !avx512::available() {
            return;
        }
        let v: Vec<Vec3> = (0..8)
            .map(|k| Vec3::new(k as f64, 10.0 + k as f64, 20.0 + k as f64))
            .collect();
        let mut back = vec![Vec3::zeros(); 8];
        let mut coords = [[0.0; 8]; 3];
        let mut expanded = [0.0; 24];
        // SAFETY: AVX-512F was detected; every pointer covers 24 numbers
        // (8 for each coordinate).
        unsafe {
            let soa = avx512::load_soa8(flat(&v).as_ptr());
            for (c, r) in coords.iter_mut().zip(soa) {
                _mm512_storeu_pd(c.as_mut_ptr(), r);
            }
            let p = flat_mut(&mut back).as_mut_ptr();
            for (k, r) in avx512::interleave8(soa).into_iter().enumerate() {
                _mm512_storeu_pd(p.add(8 * k), r);
            }
            let w = _mm512_loadu_pd([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0].as_ptr());
            for (k, r) in avx512::expand3(w).into_iter().enumerate() {
                _mm512_storeu_pd(expanded[8 * k..].as_mut_ptr(), r);
            }
        }
        assert_eq!(back, v);
        for (c, coord) in coords.iter().enumerate() {
            for (k, &e) in coord.iter().enumerate() {
                assert_eq!(e, v[k][c], "coordinate {c} of vector {k}");
            }
        }
        for (i, &e) in expanded.iter().enumerate() {
            assert_eq!(e, (i / 3) as f64, "lane {i}");
        }
    }

    /// The AVX2 permutations against the plain definition, as above for 4
    /// vectors.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_transpositions_match_the_storage_order() {
        use std::arch::x86_64::*;
        if !avx2::available() {
            return;
        }
        let v: Vec<Vec3> = (0..4)
            .map(|k| Vec3::new(k as f64, 10.0 + k as f64, 20.0 + k as f64))
            .collect();
        let mut back = vec![Vec3::zeros(); 4];
        let mut coords = [[0.0; 4]; 3];
        let mut expanded = [0.0; 12];
        // SAFETY: AVX2 and FMA were detected; every pointer covers 12
        // numbers (4 for each coordinate).
        unsafe {
            let soa = avx2::load_soa4(flat(&v).as_ptr());
            for (c, r) in coords.iter_mut().zip(soa) {
                _mm256_storeu_pd(c.as_mut_ptr(), r);
            }
            let p = flat_mut(&mut back).as_mut_ptr();
            for (k, r) in avx2::interleave4(soa).into_iter().enumerate() {
                _mm256_storeu_pd(p.add(4 * k), r);
            }
            let w = _mm256_loadu_pd([0.0, 1.0, 2.0, 3.0].as_ptr());
            for (k, r) in avx2::expand3(w).into_iter().enumerate() {
                _mm256_storeu_pd(expanded[4 * k..].as_mut_ptr(), r);
            }
        }
        assert_eq!(back, v);
        for (c, coord) in coords.iter().enumerate() {
            for (k, &e) in coord.iter().enumerate() {
                assert_eq!(e, v[k][c], "coordinate {c} of vector {k}");
            }
        }
        for (i, &e) in expanded.iter().enumerate() {
            assert_eq!(e, (i / 3) as f64, "lane {i}");
        }
    }

    /// Pushes and clones keep the elements in order, every buffer starts
    /// at its page offset through any number of reallocations, and the
    /// offsets handed out are distinct multiples of 64. (Which offset a
    /// buffer gets depends on other tests creating buffers concurrently,
    /// so the test checks each buffer against its own.)
    #[test]
    fn page_vecs_keep_their_elements_at_their_page_offsets() {
        let mut slots = PAGE_SLOTS.to_vec();
        slots.dedup();
        assert_eq!(slots.len(), PAGE_SLOTS.len());
        assert!(slots.iter().all(|s| s % 64 == 0 && *s < 4096));
        let mut bufs: Vec<PageVec> = (0..5).map(|_| PageVec::new()).collect();
        let n = 5000;
        for i in 0..n {
            for b in &mut bufs {
                b.push(Vec3::new(i as f64, 1.0, -(i as f64)));
                assert_eq!(b.as_ptr() as usize % 4096, b.slot);
            }
        }
        let copy = bufs[0].clone();
        for b in bufs.iter().chain([&copy]) {
            assert_eq!(b.len(), n);
            assert_eq!(b.as_ptr() as usize % 4096, b.slot);
            for (i, e) in b.iter().enumerate() {
                assert_eq!(*e, Vec3::new(i as f64, 1.0, -(i as f64)));
            }
        }
    }

    #[test]
    fn the_flat_view_is_the_coordinates_in_order() {
        let v = [Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)];
        assert_eq!(flat(&v), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }
}
