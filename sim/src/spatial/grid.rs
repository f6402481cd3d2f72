//! The uniform-grid spatial hash: every pair of particles closer than the
//! cutoff `h`, each pair once, in an order fixed by the positions alone.
//!
//! # Cells
//!
//! Space is cut into cubes of side `h` (the cell size equals the cutoff).
//! Particle `x` lies in the cell
//!
//! ```text
//! c(x) = (⌊x/h⌋, ⌊y/h⌋, ⌊z/h⌋)  ∈ ℤ³     (the exact floor of the real quotient)
//! ```
//!
//! If `|xᵢ − xⱼ| < h` then every coordinate differs by less than `h`, so
//! the two cells differ by at most 1 per axis: the pairs within the cutoff
//! are among the pairs of a cell with itself and its 26 neighbours. The
//! pair test is `fl(dx²) + fl(dy²) + fl(dz²) < fl(h²)` on
//! `d = fl(xᵢ − xⱼ)`; since rounding is monotone, a pair that passes it
//! has `|fl(dx)| < h` on every axis and therefore, exactly, `|xᵢ − xⱼ| < h`
//! per axis. For that argument to hold in floating point, `⌊x/h⌋` must be
//! the floor of the *real* quotient: `fl(x/h)` is rounded, and a point
//! within an ulp of a cell boundary may land on the wrong side of it. The
//! cell of such a point is decided exactly with a fused multiply-add
//! (`k h − x` is rounded once, so its sign is exact). Points exactly on a
//! boundary belong to the upper cell. Beyond `|x/h| ≥ 2⁵²` distinct
//! coordinates are at least `h` apart, and the rounded quotient (saturated
//! to `i64`) is used; saturation merges far cells, which can only add
//! candidates, never lose a pair.
//!
//! # Buckets: sorting by cell key, not a dense box
//!
//! Cells are not stored in a dense array over the bounding box (one far
//! outlier would make it astronomically large). Each particle's cell
//! coordinates, relative to the bounding box's lower corner, are packed
//! into a key (major axis first), and the particles are sorted by key with
//! a stable least-significant-digit radix sort (digits of at most 11 bits), so that
//! ties — particles of one cell — stay in index order. A scene at bounded
//! density needs `⌈bits/11⌉` passes, usually 1 to 3: `O(n)`. When the
//! three coordinate ranges do not fit into 64 bits together (far outliers),
//! the sort takes one round per axis, still linear. The major axis is the
//! one with the largest extent in cells.
//!
//! Runs of equal keys are the cells, in lexicographic order
//! `(major, middle, minor)`. Neighbours along the minor axis are adjacent
//! in that order, so the three neighbours of a cell in any row
//! `(middle + dm, major + dM)` form one contiguous run of cells and one
//! contiguous run of sorted particles. A cursor per row, moving only
//! forward as the cells are visited in order, finds them in `O(cells)`.
//!
//! # Pairs, each once: the half shell
//!
//! Each cell is paired with itself (`i < j`) and with the 13 neighbours
//! that come after it in key order: `+1` along the minor axis, and the
//! rows `(dm, dM) ∈ {(+1, 0), (−1, +1), (0, +1), (+1, +1)}` with minor
//! offsets −1, 0, +1. Every unordered pair of neighbouring cells is visited
//! exactly once, and the visiting order — cells in key order, then
//! particles in sorted order — depends on the positions only.
//!
//! # Slabs: deterministic parallel accumulation
//!
//! A cell's pairs touch particles of its own layer (major coordinate `M`) and
//! of layer `M + 1`. The layers are grouped into slabs of about
//! [`SLAB_PARTICLES`] particles (whole layers). Every particle has two
//! accumulators: one for the terms of pairs within its layer, one (the *carry*)
//! for the terms of pairs reaching it from the layer before. Slab `k` writes
//! the first kind only for its own particles, and the carry only for the layers
//! after each of its layers: from the end of its first layer to the end of the
//! layer after its last. Both ranges are disjoint from every other slab's, so
//! all slabs run at once, with no phase or barrier; each accumulator receives
//! its terms in cell order, from one slab, whatever the number of threads and
//! even whatever the slab cut. A particle's force is then its layer sum plus
//! its carry, in that order.
//!
//! # Parallel build
//!
//! Every pass of the build runs over fixed blocks of particles or cells,
//! in parallel under a parallel [`Par`]: cells and keys are maps; the
//! bounding box is an integer reduction; each radix pass counts digits
//! per block, turns the counts into per-block offsets (digit-major, so the
//! sort stays stable) and scatters the blocks at once; the cells are found
//! by counting the runs that start in each block, then writing them at the
//! blocks' offsets; neighbour links are found per block of cells, whose
//! row cursors start with a binary search. Each pass's output is unique
//! (a stable sort has one result), so the blocks and the threads change
//! nothing: the grid is the same whatever the number of threads. Only the
//! slab cut, a walk over the layers, is sequential.
//!
//! # Cost
//!
//! Building is `O(n)`: cells (3 divisions per particle), key packing, 1–3
//! radix passes of equal digits of at most 11 bits, a pass over the cells. Visiting is `O(n ρ h³)`
//! candidate tests at number density `ρ`; a crowded cell of `m` particles
//! costs `m²/2` tests, as it must when all of them interact. Buffers are
//! kept between builds: after the first evaluation of a scene, a rebuild
//! allocates nothing unless the particle or cell count grows.

use super::threads;
use crate::parallel::{self, Par};
use crate::{SimError, Vec3};

/// Target number of particles per slab (see the module docs). Slabs end at
/// layer boundaries, so a slab may hold more.
pub const SLAB_PARTICLES: usize = 1024;

/// Radix digit width (bits) of the key sort.
const DIGIT: u32 = 11;

/// A half-open range of sorted particle positions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Span {
    pub lo: u32,
    pub hi: u32,
}

/// One occupied cell: its particles and the particles of its forward
/// neighbours.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Cell {
    /// Sorted particles of the cell: `start..end`.
    pub start: u32,
    pub end: u32,
    /// End of the next cell when it is the `+1` neighbour along the minor
    /// axis (so `end..tail` is that neighbour), else `end`.
    pub tail: u32,
    /// The four forward rows of neighbours (possibly empty).
    pub rows: [Span; 4],
}

/// A run of whole layers (see the module docs).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Slab {
    /// The slab's cells, as indices into the cell list.
    pub cells: Span,
    /// The sorted particles of its cells.
    pub own: Span,
    /// The sorted particles its pairs reach in the layer after each of its
    /// layers (`next` pairs of [`SpatialGrid::visit_slab`]): from the end
    /// of its first layer to the end of the layer after its last one.
    pub next: Span,
}

#[derive(Clone, Copy, Debug, Default)]
struct Item {
    key: u64,
    idx: u32,
}

/// Counters of the last build, for reports and benchmarks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GridStats {
    /// Particles in the grid.
    pub particles: usize,
    /// Occupied cells.
    pub cells: usize,
    /// Particles in the most crowded cell.
    pub max_occupancy: usize,
    /// Slabs (units of parallel work).
    pub slabs: usize,
    /// Radix passes of the key sort.
    pub sort_passes: u32,
}

/// A uniform-grid spatial hash with cell size equal to the cutoff, rebuilt
/// from positions by [`build`](SpatialGrid::build).
///
/// ```
/// use phasespace_sim::spatial::SpatialGrid;
/// use phasespace_sim::Vec3;
///
/// let x = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.5, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0)];
/// let mut grid = SpatialGrid::new();
/// grid.build(&x, 1.0)?;
/// let mut pairs = Vec::new();
/// grid.for_each_pair(|a, b, _d, _r2| pairs.push((a, b)));
/// assert_eq!(pairs, [(0, 1)]);
/// # Ok::<(), phasespace_sim::SimError>(())
/// ```
#[derive(Clone, Debug, Default)]
pub struct SpatialGrid {
    cutoff: f64,
    h2: f64,
    /// Cell coordinates of each particle of the selection (original axes).
    coords: Vec<[i64; 3]>,
    items: Vec<Item>,
    spare: Vec<Item>,
    /// Per-block digit counts of the sort, then the blocks' offsets.
    hist: Vec<u32>,
    /// Per-block counts of cells, then the blocks' first cells.
    block_cells: Vec<u32>,
    /// First sorted particle of each cell, and `n` at the end.
    starts: Vec<u32>,
    /// Sorted position → particle index in the system.
    pub(crate) order: Vec<u32>,
    /// Positions in sorted order.
    pub(crate) pos: Vec<Vec3>,
    /// Velocities in sorted order, when the build was asked for them.
    pub(crate) vel: Vec<Vec3>,
    /// Cell coordinates of each cell, permuted to (minor, middle, major).
    keys: Vec<[i64; 3]>,
    pub(crate) cells: Vec<Cell>,
    pub(crate) slabs: Vec<Slab>,
    stats: GridStats,
}

impl SpatialGrid {
    /// An empty grid.
    pub fn new() -> Self {
        Self::default()
    }

    /// Bucket every particle of `x` for the cutoff `cutoff` (m).
    pub fn build(&mut self, x: &[Vec3], cutoff: f64) -> Result<(), SimError> {
        check_cutoff("spatial grid", cutoff)?;
        check_count(x.len())?;
        self.rebuild(Par::SEQUENTIAL, x, None, None, cutoff);
        Ok(())
    }

    /// Bucket the particles `subset` of `x` (indices into `x`, each once).
    pub fn build_subset(
        &mut self,
        x: &[Vec3],
        subset: &[usize],
        cutoff: f64,
    ) -> Result<(), SimError> {
        check_cutoff("spatial grid", cutoff)?;
        check_count(subset.len())?;
        if let Some(&index) = subset.iter().find(|&&i| i >= x.len()) {
            return Err(SimError::ParticleOutOfRange {
                owner: "spatial grid",
                index,
                len: x.len(),
            });
        }
        self.rebuild(Par::SEQUENTIAL, x, None, Some(subset), cutoff);
        Ok(())
    }

    /// The cutoff of the last build (m).
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// Counters of the last build.
    pub fn stats(&self) -> GridStats {
        self.stats
    }

    /// Call `visit(a, b, d, r²)` for every pair of particles closer than the
    /// cutoff, once per pair, with `a < b` (indices into the system),
    /// `d = x_a − x_b` and `r² = |d|²`, in the grid's deterministic order.
    pub fn for_each_pair(&self, mut visit: impl FnMut(usize, usize, Vec3, f64)) {
        for slab in &self.slabs {
            self.visit_slab(slab, |i, j, d, r2, _| {
                let (a, b) = (self.order[i] as usize, self.order[j] as usize);
                if a < b {
                    visit(a, b, *d, r2);
                } else {
                    visit(b, a, -d, r2);
                }
            });
        }
    }

    /// The number of candidate pairs a visit tests (the work of
    /// [`for_each_pair`](Self::for_each_pair)): for each cell of `m`
    /// particles, `m (m − 1)/2` pairs within it and `m` times the particles
    /// of its forward neighbours. `O(cells)`.
    pub fn candidate_tests(&self) -> u64 {
        self.cells
            .iter()
            .map(|c| {
                let m = u64::from(c.end - c.start);
                let rows: u64 = c.rows.iter().map(|r| u64::from(r.hi - r.lo)).sum();
                m * m.saturating_sub(1) / 2 + m * (u64::from(c.tail - c.end) + rows)
            })
            .sum()
    }

    /// The pairs within the cutoff as `(a, b)` with `a < b`, in the grid's
    /// order (allocates; for tests and tools).
    pub fn pairs(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        self.for_each_pair(|a, b, _, _| out.push((a, b)));
        out
    }

    /// Call `visit(i, j, d, r², next)` for every pair of the slab within
    /// the cutoff; `i < j` are sorted positions, `d = pos[i] − pos[j]`; `i`
    /// lies in the slab's cells, and `j` in the same layer as `i`, or in
    /// the next layer when `next` (a row at major offset `+1`).
    #[inline]
    pub(crate) fn visit_slab(
        &self,
        slab: &Slab,
        mut visit: impl FnMut(usize, usize, &Vec3, f64, bool),
    ) {
        let h2 = self.h2;
        let pos = &self.pos[..];
        for cell in &self.cells[slab.cells.lo as usize..slab.cells.hi as usize] {
            for i in cell.start as usize..cell.end as usize {
                let xi = pos[i];
                let [r0, r1, r2, r3] = cell.rows;
                let ranges = [
                    (i + 1, cell.tail as usize),
                    (r0.lo as usize, r0.hi as usize),
                    (r1.lo as usize, r1.hi as usize),
                    (r2.lo as usize, r2.hi as usize),
                    (r3.lo as usize, r3.hi as usize),
                ];
                for (r, (lo, hi)) in ranges.into_iter().enumerate() {
                    // Ranges 0 and 1 (the minor neighbour, row (+1, 0)) are
                    // in the layer of `i`, the other rows in the next one.
                    let next = r >= 2;
                    for (j, xj) in pos[lo..hi].iter().enumerate() {
                        let d = xi - xj;
                        let q = d.x * d.x + d.y * d.y + d.z * d.z;
                        if q < h2 {
                            visit(i, lo + j, &d, q, next);
                        }
                    }
                }
            }
        }
    }

    /// Rebuild for `x` (all particles, or `subset`), gathering the
    /// velocities `v` in sorted order too when given, splitting every pass
    /// over threads when `par` is parallel (the result is the same either
    /// way: each pass's output is unique). Inputs are valid.
    pub(crate) fn rebuild(
        &mut self,
        par: Par,
        x: &[Vec3],
        v: Option<&[Vec3]>,
        subset: Option<&[usize]>,
        cutoff: f64,
    ) {
        self.cutoff = cutoff;
        self.h2 = cutoff * cutoff;
        let n = subset.map_or(x.len(), <[usize]>::len);
        let global = |k: usize| subset.map_or(k, |s| s[k]);

        // Cells, and their bounding box (integer: exact in any order).
        self.coords.resize(n, [0; 3]);
        threads::map_into(par, &mut self.coords, |k| {
            let p = x[global(k)];
            [
                cell_coord(p.x, cutoff),
                cell_coord(p.y, cutoff),
                cell_coord(p.z, cutoff),
            ]
        });
        let coords = &self.coords;
        let (lo, hi) = threads::reduce_blocks(
            par,
            n,
            threads::BLOCK,
            &|r| {
                let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
                for c in &coords[r] {
                    for a in 0..3 {
                        lo[a] = lo[a].min(c[a]);
                        hi[a] = hi[a].max(c[a]);
                    }
                }
                (lo, hi)
            },
            &|(l0, h0), (l1, h1)| {
                (
                    std::array::from_fn(|a| l0[a].min(l1[a])),
                    std::array::from_fn(|a| h0[a].max(h1[a])),
                )
            },
        )
        .unwrap_or(([0; 3], [0; 3]));
        let extent = |a: usize| hi[a].wrapping_sub(lo[a]) as u64;
        let bits = |a: usize| 64 - extent(a).leading_zeros();
        // Major axis: the largest extent; then the middle one.
        let mut axes = [0usize, 1, 2];
        axes.sort_by_key(|&a| (extent(a), a));
        let [minor, middle, major] = axes;
        let (b0, b1, b2) = (bits(minor), bits(middle), bits(major));
        let rel = move |c: &[i64; 3], a: usize| c[a].wrapping_sub(lo[a]) as u64;

        // Sort by cell key (stable: a cell's particles stay in index order).
        self.items.resize(n, Item::default());
        let mut passes = 0;
        let packed = b0 + b1 + b2 <= 64;
        if packed {
            threads::map_into(par, &mut self.items, |k| {
                let c = &coords[k];
                Item {
                    key: shl(rel(c, major), b0 + b1) | shl(rel(c, middle), b0) | rel(c, minor),
                    idx: k as u32,
                }
            });
            passes += radix_sort(
                par,
                &mut self.items,
                &mut self.spare,
                &mut self.hist,
                b0 + b1 + b2,
            );
        } else {
            for (round, (axis, b)) in [(minor, b0), (middle, b1), (major, b2)]
                .into_iter()
                .enumerate()
            {
                let first = round == 0;
                parallel::for_chunks(par, [&mut self.items[..]], threads::BLOCK, &|base, [it]| {
                    for (k, item) in it.iter_mut().enumerate() {
                        let idx = if first { (base + k) as u32 } else { item.idx };
                        *item = Item {
                            key: rel(&coords[idx as usize], axis),
                            idx,
                        };
                    }
                });
                passes += radix_sort(par, &mut self.items, &mut self.spare, &mut self.hist, b);
            }
        }

        // Sorted order and positions.
        let items = &self.items;
        self.order.resize(n, 0);
        threads::map_into(par, &mut self.order, |k| {
            global(items[k].idx as usize) as u32
        });
        let order = &self.order;
        self.pos.resize(n, Vec3::zeros());
        match v {
            None => threads::map_into(par, &mut self.pos, |k| x[order[k] as usize]),
            Some(v) => {
                self.vel.resize(n, Vec3::zeros());
                let out = [&mut self.pos[..], &mut self.vel[..]];
                parallel::for_chunks(par, out, threads::BLOCK, &|base, [p, w]| {
                    for (k, (pk, wk)) in p.iter_mut().zip(w).enumerate() {
                        let o = order[base + k] as usize;
                        *pk = x[o];
                        *wk = v[o];
                    }
                });
            }
        }

        // Cells: runs of equal coordinates, as (minor, middle, major).
        let (m0, m1) = (mask(b0), mask(b1));
        let cell_of = |it: &Item| -> [i64; 3] {
            if packed {
                let v = it.key;
                [
                    lo[minor].wrapping_add((v & m0) as i64),
                    lo[middle].wrapping_add((shr(v, b0) & m1) as i64),
                    lo[major].wrapping_add(shr(v, b0 + b1) as i64),
                ]
            } else {
                let c = &coords[it.idx as usize];
                [c[minor], c[middle], c[major]]
            }
        };
        // Packed keys are equal exactly when the cells are.
        let same = |a: &Item, b: &Item| {
            if packed {
                a.key == b.key
            } else {
                cell_of(a) == cell_of(b)
            }
        };
        find_cells(
            par,
            &self.items,
            &cell_of,
            &same,
            &mut self.block_cells,
            &mut self.starts,
            &mut self.keys,
        );
        self.link_neighbours(par);
        self.cut_slabs();

        self.stats = GridStats {
            particles: n,
            cells: self.cells.len(),
            max_occupancy: self
                .starts
                .windows(2)
                .map(|w| (w[1] - w[0]) as usize)
                .max()
                .unwrap_or(0),
            slabs: self.slabs.len(),
            sort_passes: passes,
        };
    }

    /// Find each cell's forward neighbours (module docs, "half shell"), in
    /// parallel blocks of cells; each block starts its row cursors with a
    /// binary search.
    fn link_neighbours(&mut self, par: Par) {
        const ROWS: [(i64, i64); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];
        let (keys, starts) = (&self.keys[..], &self.starts[..]);
        let count = keys.len();
        self.cells.resize(count, Cell::default());
        let block = block_len(count);
        parallel::for_chunks(par, [&mut self.cells[..]], block, &|base, [out]| {
            let mut cursor = [None::<usize>; 4];
            for (k, cell) in out.iter_mut().enumerate() {
                let ci = base + k;
                let [m0, m1, m2] = keys[ci];
                let end = starts[ci + 1];
                let next_in_row = ci + 1 < count && {
                    let [n0, n1, n2] = keys[ci + 1];
                    n1 == m1 && n2 == m2 && m0.checked_add(1) == Some(n0)
                };
                let mut rows = [Span::default(); 4];
                for (r, &(d1, d2)) in ROWS.iter().enumerate() {
                    let (Some(r1), Some(r2)) = (m1.checked_add(d1), m2.checked_add(d2)) else {
                        continue;
                    };
                    let first = [m0.saturating_sub(1), r1, r2];
                    let last = [m0.saturating_add(1), r1, r2];
                    let c = cursor[r]
                        .get_or_insert_with(|| keys.partition_point(|k| key_less(k, &first)));
                    while *c < count && key_less(&keys[*c], &first) {
                        *c += 1;
                    }
                    let mut stop = *c;
                    while stop < count && !key_less(&last, &keys[stop]) {
                        stop += 1;
                    }
                    if stop > *c {
                        rows[r] = Span {
                            lo: starts[*c],
                            hi: starts[stop],
                        };
                    }
                }
                *cell = Cell {
                    start: starts[ci],
                    end,
                    tail: if next_in_row { starts[ci + 2] } else { end },
                    rows,
                };
            }
        });
    }

    /// Group the layers into slabs of about [`SLAB_PARTICLES`] particles
    /// (whole layers; module docs, "Slabs").
    fn cut_slabs(&mut self) {
        self.slabs.clear();
        let (keys, starts) = (&self.keys, &self.starts);
        let count = keys.len();
        // One past the last cell of the layer of cell `c`.
        let layer_end = |mut c: usize| {
            let layer = keys[c][2];
            while c + 1 < count && keys[c + 1][2] == layer {
                c += 1;
            }
            c + 1
        };
        let mut first = 0usize;
        while first < count {
            let start = starts[first];
            let first_layer_end = layer_end(first);
            let mut end = first_layer_end;
            while end < count && starts[end] - start < SLAB_PARTICLES as u32 {
                end = layer_end(end);
            }
            let adjacent = end < count && keys[end - 1][2].checked_add(1) == Some(keys[end][2]);
            let next_hi = if adjacent {
                starts[layer_end(end)]
            } else {
                starts[end]
            };
            self.slabs.push(Slab {
                cells: Span {
                    lo: first as u32,
                    hi: end as u32,
                },
                own: Span {
                    lo: start,
                    hi: starts[end],
                },
                next: Span {
                    lo: starts[first_layer_end],
                    hi: next_hi,
                },
            });
            first = end;
        }
        debug_assert!(self.slabs.windows(2).all(|w| w[0].own.hi == w[1].own.lo
            && w[0].next.lo <= w[0].next.hi
            && w[0].next.hi <= w[1].next.lo));
    }
}

/// The cells of the sorted items: `starts` (each cell's first sorted
/// particle, then `n`) and `keys` (the cells' permuted coordinates),
/// block by block: count the cells starting in each block, then write
/// them at the blocks' offsets.
fn find_cells(
    par: Par,
    items: &[Item],
    cell_of: &(impl Fn(&Item) -> [i64; 3] + Sync),
    same: &(impl Fn(&Item, &Item) -> bool + Sync),
    block_cells: &mut Vec<u32>,
    starts: &mut Vec<u32>,
    keys: &mut Vec<[i64; 3]>,
) {
    let n = items.len();
    let block = block_len(n);
    let blocks = n.div_ceil(block);
    let opens_cell = |k: usize| k == 0 || !same(&items[k], &items[k - 1]);
    let range = |b: usize| b * block..((b + 1) * block).min(n);
    block_cells.resize(blocks + 1, 0);
    threads::map_blocks(par, &mut block_cells[..blocks], 1, |b| {
        range(b).filter(|&k| opens_cell(k)).count() as u32
    });
    let mut sum = 0;
    for c in &mut block_cells[..blocks] {
        let here = *c;
        *c = sum;
        sum += here;
    }
    block_cells[blocks] = sum;
    let count = sum as usize;
    starts.resize(count + 1, 0);
    keys.resize(count, [0; 3]);
    threads::for_ranges(
        par,
        block_cells,
        &mut starts[..count],
        &mut keys[..],
        &|b, starts, keys| {
            for (c, k) in range(b).filter(|&k| opens_cell(k)).enumerate() {
                starts[c] = k as u32;
                keys[c] = cell_of(&items[k]);
            }
        },
    );
    starts[count] = n as u32;
}

/// Items per block of the parallel passes over `n` items: about 16
/// blocks, at least 512 items each (the partition does not change any
/// result).
fn block_len(n: usize) -> usize {
    n.div_ceil(16).clamp(512, 1 << 16)
}

/// `v << s`, 0 when `s ≥ 64`.
#[inline]
fn shl(v: u64, s: u32) -> u64 {
    v.checked_shl(s).unwrap_or(0)
}

/// `v >> s`, 0 when `s ≥ 64`.
#[inline]
fn shr(v: u64, s: u32) -> u64 {
    v.checked_shr(s).unwrap_or(0)
}

/// The low `bits` bits set.
#[inline]
fn mask(bits: u32) -> u64 {
    shl(1, bits).wrapping_sub(1)
}

/// Lexicographic order of permuted cell keys, major axis first.
#[inline]
fn key_less(a: &[i64; 3], b: &[i64; 3]) -> bool {
    (a[2], a[1], a[0]) < (b[2], b[1], b[0])
}

/// The exact `⌊x/h⌋` (see the module docs), saturated to `i64`.
#[inline]
pub(crate) fn cell_coord(x: f64, h: f64) -> i64 {
    const EXACT_LIMIT: f64 = 4_503_599_627_370_496.0; // 2⁵²
    const SLACK: f64 = 1.0 / 1_125_899_906_842_624.0; // 2⁻⁵⁰
    let q = x / h;
    if q.is_nan() || q.abs() >= EXACT_LIMIT {
        // Huge or infinite: saturating conversion (NaN becomes 0).
        return q as i64;
    }
    // ⌊q⌋ without a libm call: truncation is exact below 2⁵².
    let t = q as i64 as f64;
    let mut k = if t > q { t - 1.0 } else { t };
    // `q − k` is exact; |q − x/h| ≤ ½ ulp(q), far below the slack.
    let frac = q - k;
    let slack = (q.abs() + 1.0) * SLACK;
    if frac <= slack || frac >= 1.0 - slack {
        // Within rounding of a boundary: decide k h ≤ x < (k + 1) h exactly.
        if k.mul_add(h, -x) > 0.0 {
            k -= 1.0;
        } else if (k + 1.0).mul_add(h, -x) <= 0.0 {
            k += 1.0;
        }
    }
    k as i64
}

/// Stable LSD radix sort of `items` by the low `bits` bits of their keys;
/// returns the number of passes. `⌈bits/11⌉` passes of equal digits of at
/// most 11 bits; each pass counts digits per block of items, turns the
/// counts into each block's offsets (digit-major, so equal digits keep the
/// items' order), and scatters the blocks in parallel. A stable sort's
/// output is unique, so the blocks and threads do not change it.
fn radix_sort(
    par: Par,
    items: &mut Vec<Item>,
    spare: &mut Vec<Item>,
    hist: &mut Vec<u32>,
    bits: u32,
) -> u32 {
    let n = items.len();
    if bits == 0 || n < 2 {
        return 0;
    }
    let rounds = bits.div_ceil(DIGIT);
    let digit = bits.div_ceil(rounds);
    let radix = 1usize << digit;
    let block = block_len(n);
    let blocks = n.div_ceil(block);
    hist.resize(blocks * radix, 0);
    spare.resize(n, Item::default());
    let mut passes = 0;
    let mut shift = 0;
    while shift < bits {
        let mask = radix as u64 - 1;
        let digit_of = |it: &Item| ((it.key >> shift) & mask) as usize;
        let src = &items[..];
        let range = |b: usize| b * block..((b + 1) * block).min(n);
        parallel::for_chunks(par, [&mut hist[..]], radix, &|base, [h]| {
            h.fill(0);
            for it in &src[range(base / radix)] {
                h[digit_of(it)] += 1;
            }
        });
        // Offsets, digit-major then block; a digit shared by every key
        // needs no pass.
        let mut sum = 0u32;
        let mut shared = false;
        for d in 0..radix {
            let before = sum;
            for b in 0..blocks {
                let c = &mut hist[b * radix + d];
                let here = *c;
                *c = sum;
                sum += here;
            }
            shared |= (sum - before) as usize == n;
        }
        if !shared {
            let out = threads::Scatter::new(&mut spare[..]);
            parallel::for_chunks(par, [&mut hist[..]], radix, &|base, [h]| {
                for it in &src[range(base / radix)] {
                    let d = digit_of(it);
                    // SAFETY: the offsets partition `0..n` (exclusive sums
                    // of the counts): each destination is written once.
                    unsafe { out.write(h[d] as usize, *it) };
                    h[d] += 1;
                }
            });
            std::mem::swap(items, spare);
            passes += 1;
        }
        shift += digit;
    }
    passes
}

/// Require a positive, finite cutoff.
pub(crate) fn check_cutoff(owner: &'static str, cutoff: f64) -> Result<(), SimError> {
    if cutoff.is_finite() && cutoff > 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            owner,
            parameter: "cutoff",
            expected: "positive and finite",
            value: cutoff,
        })
    }
}

/// Sorted positions are `u32`.
fn check_count(n: usize) -> Result<(), SimError> {
    if n <= u32::MAX as usize {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            owner: "spatial grid",
            parameter: "particle count",
            expected: "at most 2³² − 1",
            value: n as f64,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_coord_is_the_exact_floor_at_boundaries() {
        let h = 0.1;
        for k in -1000i64..1000 {
            let x = k as f64 * h;
            let c = cell_coord(x, h);
            // c h ≤ x < (c + 1) h, decided exactly.
            assert!((c as f64).mul_add(h, -x) <= 0.0, "x = {x}, c = {c}");
            assert!(((c + 1) as f64).mul_add(h, -x) > 0.0, "x = {x}, c = {c}");
            for y in [next_down(x), next_up(x)] {
                let c = cell_coord(y, h);
                assert!((c as f64).mul_add(h, -y) <= 0.0);
                assert!(((c + 1) as f64).mul_add(h, -y) > 0.0);
            }
        }
    }

    #[test]
    fn far_and_non_finite_coordinates_saturate() {
        assert_eq!(cell_coord(1e300, 1.0), i64::MAX);
        assert_eq!(cell_coord(-1e300, 1e-3), i64::MIN);
        assert_eq!(cell_coord(f64::NAN, 1.0), 0);
        assert_eq!(cell_coord(3e15, 1.0), 3_000_000_000_000_000);
    }

    #[test]
    fn radix_sort_is_stable() {
        let mut items: Vec<Item> = (0..5000u32)
            .map(|i| Item {
                key: u64::from((i * 7919) % 13) << 20,
                idx: i,
            })
            .collect();
        let mut spare = Vec::new();
        radix_sort(Par::SEQUENTIAL, &mut items, &mut spare, &mut Vec::new(), 24);
        assert!(items
            .windows(2)
            .all(|w| (w[0].key, w[0].idx) < (w[1].key, w[1].idx)));
    }

    /// A cloud of `n` points: a dense cluster, a sparse halo, and (when
    /// `outlier`) one point so far away that the keys do not pack.
    fn cloud(n: usize, outlier: bool) -> Vec<Vec3> {
        let mut rng = crate::spatial::scene::XorShift64Star::new(11);
        let mut x: Vec<Vec3> = (0..n)
            .map(|i| {
                let s = if i % 3 == 0 { 0.05 } else { 1.0 };
                Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * s
            })
            .collect();
        if outlier {
            x[n / 2] = Vec3::new(1e300, -3.0, 0.5);
        }
        x
    }

    #[test]
    fn a_reused_grid_equals_a_fresh_one() {
        // Buffers left over from a bigger build must not leak into a smaller one.
        let mut reused = SpatialGrid::new();
        for (n, outlier) in [(9000, false), (700, false), (5000, true), (300, false)] {
            let x = cloud(n, outlier);
            reused.build(&x, 0.04).unwrap();
            let mut fresh = SpatialGrid::new();
            fresh.build(&x, 0.04).unwrap();
            assert_eq!(reused.order, fresh.order, "n = {n}");
            assert_eq!(reused.pairs(), fresh.pairs(), "n = {n}");
            assert_eq!(reused.stats(), fresh.stats(), "n = {n}");
        }
    }

    #[cfg(feature = "parallel")]
    #[test]
    fn a_parallel_build_equals_a_sequential_one() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        for outlier in [false, true] {
            let x = cloud(20_000, outlier);
            let mut one = SpatialGrid::new();
            one.rebuild(Par::SEQUENTIAL, &x, None, None, 0.03);
            let mut two = SpatialGrid::new();
            pool.install(|| two.rebuild(Par::new(true), &x, None, None, 0.03));
            assert!(one.stats().sort_passes > 0 && one.stats().slabs > 4);
            assert_eq!(one.order, two.order);
            assert_eq!(one.starts, two.starts);
            assert_eq!(one.pairs(), two.pairs());
            assert_eq!(one.stats(), two.stats());
        }
    }

    fn next_up(x: f64) -> f64 {
        if x == 0.0 {
            return f64::from_bits(1);
        }
        f64::from_bits(if x > 0.0 {
            x.to_bits() + 1
        } else {
            x.to_bits() - 1
        })
    }

    fn next_down(x: f64) -> f64 {
        -next_up(-x)
    }
}
