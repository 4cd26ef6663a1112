//! Sorted cell-list neighbour search.
//!
//! [`CellGrid`] bins particles into cubic cells of edge ≥ the search radius with a counting sort,
//! so every neighbour of a particle lies in its own or an adjacent cell. The sort order is also used
//! to re-order the particle arrays for memory locality ([`crate::particles::Particles::permute`]).
//!
//! [`NeighborList`] is a compressed (CSR) list of all ordered pairs (i, j ≠ i) closer than
//! `radius = 2h + skin`, built in parallel and in a fixed order, so that every gather loop over it
//! gives the same bits for any thread count. The skin lets one list serve several stages and
//! steps as long as no two particles moved more than `skin` relative to each other since the
//! list was built ([`NeighborList::covers`]).
//!
//! [`brute_force_pairs`] is the O(N²) reference the tests compare against.

use crate::math::{Real, Vector};
use rayon::prelude::*;

/// Particles binned into cells by a counting sort.
#[derive(Clone, Debug)]
pub struct CellGrid<const D: usize> {
    origin: Vector<D>,
    inv_cell: Real,
    dims: [usize; D],
    /// `cell_start[c]..cell_start[c+1]` indexes `order` for the particles of cell `c`.
    cell_start: Vec<u32>,
    /// Particle indices sorted by cell (stable: by index within a cell).
    order: Vec<u32>,
    /// Cell of each particle.
    cell_of: Vec<u32>,
}

/// Error when the particle cloud cannot be binned (non-finite coordinates or an absurd extent).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    #[error("particle {index} has a non-finite position")]
    NonFinite { index: usize },
    #[error(
        "the particle cloud spans {cells:.3e} cells for {particles} particles: particles have \
         escaped far from the fluid"
    )]
    TooManyCells { cells: f64, particles: usize },
    /// A collective build failed on another rank (which reports the particle).
    #[error("another rank found a non-finite position")]
    Elsewhere,
}

/// The cells of a grid: origin, cell size and counts per axis. In one process the frame of the
/// particles' bounding box; in a distributed run the frame of the global bounding box, the same
/// on every rank ([`Frame::global`]), so that a particle is in the same cell on every rank.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<const D: usize> {
    pub origin: Vector<D>,
    pub inv_cell: Real,
    pub dims: [usize; D],
    pub cells: usize,
}

impl<const D: usize> Frame<D> {
    /// The frame of `pos` with cells of edge ≥ `cell` (slightly enlarged to absorb rounding in
    /// the binning).
    pub fn local(pos: &[Vector<D>], cell: Real) -> Result<Self, GridError> {
        if let Some(i) = pos.par_iter().position_first(|p| !p.is_finite()) {
            return Err(GridError::NonFinite { index: i });
        }
        let (lo, hi) = bounding_box(pos);
        Self::of_box(lo, hi, pos.len(), cell, |k| {
            pos.iter().map(|p| p[k]).collect()
        })
    }

    /// The frame of the owned positions of all ranks of `scope` (collective): the same on every
    /// rank, and the frame [`Frame::local`] gives for all particles in one process.
    pub fn global(
        pos: &[Vector<D>],
        scope: crate::comm::Scope<'_>,
        cell: Real,
    ) -> Result<Self, GridError> {
        let owned = &pos[..scope.owned.min(pos.len())];
        let bad = owned.par_iter().position_first(|p| !p.is_finite());
        if scope.comm.any(bad.is_some()) {
            return Err(match bad {
                Some(index) => GridError::NonFinite { index },
                None => GridError::Elsewhere,
            });
        }
        let (lo, hi) = bounding_box(owned);
        // (an empty rank adds nothing to the box)
        let mut ext = vec![Real::NEG_INFINITY; 2 * D];
        if !owned.is_empty() {
            for k in 0..D {
                ext[k] = -lo[k];
                ext[D + k] = hi[k];
            }
        }
        scope.comm.max(&mut ext);
        let mut n = [owned.len() as u64];
        scope.comm.sum_u64(&mut n);
        let (mut lo, mut hi) = (Vector::<D>::ZERO, Vector::<D>::ZERO);
        if n[0] > 0 {
            for k in 0..D {
                lo[k] = -ext[k];
                hi[k] = ext[D + k];
            }
        }
        Self::of_box(lo, hi, n[0] as usize, cell, |k| {
            // every rank's coordinates along axis k (only for a cloud with far outliers)
            let mine: Vec<u8> = owned.iter().flat_map(|p| p[k].to_le_bytes()).collect();
            scope
                .comm
                .allgather(mine)
                .iter()
                .flat_map(|b| {
                    b.chunks_exact(8)
                        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                })
                .collect()
        })
    }

    /// The frame of the box [lo, hi] of `n` particles; `coords(k)` gives all coordinates along
    /// axis k (needed only when far outliers blow the box up).
    fn of_box(
        mut lo: Vector<D>,
        mut hi: Vector<D>,
        n: usize,
        cell: Real,
        coords: impl Fn(usize) -> Vec<Real>,
    ) -> Result<Self, GridError> {
        assert!(cell > 0.0);
        let cell = cell * (1.0 + 1e-9);
        let mut dims = [1usize; D];
        let mut total = CellGrid::<D>::count_cells(lo, hi, cell, &mut dims);
        // A few particles flung far away (splash jets) would blow the grid up: bin over the
        // bulk of the cloud (0.1%–99.9% per axis, at least 16 particles trimmed, plus one cell)
        // and clamp the outliers into
        // the edge cells. Clamping is 1-Lipschitz in cell units, so every pair closer than a
        // cell still lands in adjacent cells: the candidates stay a superset of the neighbours.
        let cap = 16.0 * n as f64 + 4096.0;
        if total > cap {
            for k in 0..D {
                let mut xs = coords(k);
                let n = xs.len();
                let a = (n / 1000).max(16).min(n / 4);
                let b = n - 1 - a;
                let lo_k = *xs.select_nth_unstable_by(a, |x, y| x.total_cmp(y)).1;
                let hi_k = *xs.select_nth_unstable_by(b, |x, y| x.total_cmp(y)).1;
                lo[k] = lo_k - cell;
                hi[k] = hi_k + cell;
            }
            total = CellGrid::<D>::count_cells(lo, hi, cell, &mut dims);
        }
        if total > cap {
            return Err(GridError::TooManyCells {
                cells: total,
                particles: n,
            });
        }
        Ok(Self {
            origin: lo,
            inv_cell: 1.0 / cell,
            dims,
            cells: total as usize,
        })
    }

    /// The cell coordinates of position `p` (clamped into the frame).
    #[inline]
    pub fn coords(&self, p: Vector<D>) -> [usize; D] {
        CellGrid::<D>::cell_coords(p, self.origin, self.inv_cell, &self.dims)
    }

    /// The linear index of the cell of `p` (axis 0 fastest).
    #[inline]
    pub fn index(&self, p: Vector<D>) -> usize {
        CellGrid::<D>::cell_index_of(p, self.origin, self.inv_cell, &self.dims)
    }
}

/// The bounding box of `pos` (min and max are exact: any split gives the same box); the origin
/// for an empty set.
fn bounding_box<const D: usize>(pos: &[Vector<D>]) -> (Vector<D>, Vector<D>) {
    let empty = (
        Vector::<D>([Real::INFINITY; D]),
        Vector::<D>([Real::NEG_INFINITY; D]),
    );
    if pos.is_empty() {
        return (Vector::ZERO, Vector::ZERO);
    }
    pos.par_chunks(8192)
        .map(|c| {
            let (mut lo, mut hi) = empty;
            for p in c {
                for k in 0..D {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            (lo, hi)
        })
        .reduce(
            || empty,
            |(mut a, mut b), (c, d)| {
                for k in 0..D {
                    a[k] = a[k].min(c[k]);
                    b[k] = b[k].max(d[k]);
                }
                (a, b)
            },
        )
}

impl<const D: usize> CellGrid<D> {
    /// Bin `pos` into cells of edge `cell` (slightly enlarged to absorb rounding in the binning).
    pub fn new(pos: &[Vector<D>], cell: Real) -> Result<Self, GridError> {
        let mut g = Self::empty();
        g.rebuild(pos, cell)?;
        Ok(g)
    }

    /// A grid of no particles (to be filled by [`Self::rebuild_in`]).
    pub fn empty() -> Self {
        Self {
            origin: Vector::ZERO,
            inv_cell: 1.0,
            dims: [1; D],
            cell_start: vec![0, 0],
            order: Vec::new(),
            cell_of: Vec::new(),
        }
    }

    /// [`Self::new`] in place, reusing the allocations.
    pub fn rebuild(&mut self, pos: &[Vector<D>], cell: Real) -> Result<(), GridError> {
        let frame = Frame::local(pos, cell)?;
        self.rebuild_in(pos, &frame, None);
        Ok(())
    }

    /// Bin `pos` into the cells of `frame`. Within a cell the particles are in index order, or
    /// in the order of `keys` where given (a distributed run: the global order, so that every
    /// rank sees the candidates of a cell in the order of the single-process run).
    pub fn rebuild_in(&mut self, pos: &[Vector<D>], frame: &Frame<D>, keys: Option<&[u64]>) {
        let (lo, inv_cell, dims) = (frame.origin, frame.inv_cell, frame.dims);
        let ncells = frame.cells;
        pos.par_iter()
            .map(|p| Self::cell_index_of(*p, lo, inv_cell, &dims) as u32)
            .collect_into_vec(&mut self.cell_of);
        self.cell_start.clear();
        self.cell_start.resize(ncells + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        // counting sort, stable: cursors start at cell_start and end at the next cell's start
        self.order.clear();
        self.order.resize(pos.len(), 0);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.cell_start[c as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        // the cursors now hold each cell's end = the next cell's start: shift back
        for c in (1..=ncells).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
        if let Some(keys) = keys {
            assert_eq!(keys.len(), pos.len(), "one key per particle");
            for c in 0..ncells {
                let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                if e - s > 1 {
                    self.order[s..e].sort_unstable_by_key(|&i| keys[i as usize]);
                }
            }
        }
        self.origin = lo;
        self.inv_cell = inv_cell;
        self.dims = dims;
    }

    fn count_cells(lo: Vector<D>, hi: Vector<D>, cell: Real, dims: &mut [usize; D]) -> f64 {
        let mut total = 1.0f64;
        for k in 0..D {
            let n = ((hi[k] - lo[k]) / cell).floor() + 1.0;
            total *= n;
            dims[k] = n.min(u32::MAX as f64) as usize;
        }
        total
    }

    #[inline(always)]
    fn cell_coords(
        p: Vector<D>,
        origin: Vector<D>,
        inv_cell: Real,
        dims: &[usize; D],
    ) -> [usize; D] {
        let mut c = [0usize; D];
        for k in 0..D {
            let x = ((p[k] - origin[k]) * inv_cell).floor();
            c[k] = (x.max(0.0) as usize).min(dims[k] - 1);
        }
        c
    }

    #[inline(always)]
    fn cell_index_of(p: Vector<D>, origin: Vector<D>, inv_cell: Real, dims: &[usize; D]) -> usize {
        let c = Self::cell_coords(p, origin, inv_cell, dims);
        let mut idx = 0;
        for k in (0..D).rev() {
            idx = idx * dims[k] + c[k];
        }
        idx
    }

    /// Particle indices sorted by cell: the permutation for [`crate::particles::Particles::permute`].
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Grid coordinates of cell `c` (axis 0 fastest).
    #[inline(always)]
    fn coords(&self, c: usize) -> [usize; D] {
        let mut coords = [0usize; D];
        let mut rest = c;
        for k in 0..D {
            coords[k] = rest % self.dims[k];
            rest /= self.dims[k];
        }
        coords
    }

    /// Call `f(s, e)` for the ranges `order[s..e]` holding the particles of the cells adjacent
    /// to (and including) the cell of particle `i`: one range per row of 3 cells along axis 0
    /// (cells of a row are consecutive), rows in increasing cell order: the candidates come in
    /// a fixed order (cells in increasing index, particles by index within a cell).
    #[inline(always)]
    pub fn for_each_row(&self, i: usize, mut f: impl FnMut(usize, usize)) {
        self.for_each_row_numbered(i, |_, s, e| f(s, e));
    }

    /// [`Self::for_each_row`] with each row's number `o` in `0..3^(D−1)` (the row's offsets
    /// along axes 1.. in base 3, axis 1 fastest; rows outside the grid are skipped, numbers
    /// kept): `f(o, s, e)`.
    #[inline(always)]
    pub fn for_each_row_numbered(&self, i: usize, mut f: impl FnMut(usize, usize, usize)) {
        let coords = self.coords(self.cell_of[i] as usize);
        let x_lo = coords[0].saturating_sub(1);
        let x_hi = (coords[0] + 1).min(self.dims[0] - 1);
        let n_rows = 3usize.pow(D as u32 - 1);
        'rows: for o in 0..n_rows {
            let mut idx = 0usize;
            let mut oo = o;
            let mut stride = self.dims[0];
            for k in 1..D {
                let ck = coords[k] as isize + (oo % 3) as isize - 1;
                oo /= 3;
                if ck < 0 || ck >= self.dims[k] as isize {
                    continue 'rows;
                }
                idx += ck as usize * stride;
                stride *= self.dims[k];
            }
            let (s, e) = (
                self.cell_start[idx + x_lo] as usize,
                self.cell_start[idx + x_hi + 1] as usize,
            );
            if e > s {
                f(o, s, e);
            }
        }
    }

    /// Heap bytes held by the grid.
    pub fn heap_bytes(&self) -> usize {
        (self.cell_start.capacity() + self.order.capacity() + self.cell_of.capacity()) * 4
    }

    /// Grid geometry, for diagnostics.
    pub fn dims(&self) -> [usize; D] {
        self.dims
    }

    pub fn origin(&self) -> Vector<D> {
        self.origin
    }

    pub fn cell_size(&self) -> Real {
        1.0 / self.inv_cell
    }
}

/// Compressed list of neighbours within `radius`, built from a [`CellGrid`].
#[derive(Clone, Debug, Default)]
pub struct NeighborList<const D: usize> {
    offsets: Vec<usize>,
    /// The neighbours as absolute indices (used when some particle's neighbours span more than
    /// 2¹⁶ indices) ...
    indices: Vec<u32>,
    /// ... or, usually (particles sorted by cell keep neighbours close in memory), as 16-bit
    /// offsets from a per-particle base ([`ListFormat::Narrow`]), or where the span of a
    /// particle's neighbours exceeds 2¹⁶ (a large 3D cloud: the cell layers above and below are
    /// far in memory) as 16-bit entries of a row number (4 bits) and an offset (12 bits) from
    /// that row's base ([`ListFormat::Rows`]): half the memory of the list.
    narrow: Vec<u16>,
    base: Vec<u32>,
    /// The row bases of [`ListFormat::Rows`]: 3^(D−1) per particle (empty otherwise).
    row_base: Vec<u32>,
    /// [`ListFormat::Gaps`]: the coded entries ([`encode_gaps`]), one stream; each chunk's (of
    /// [`CHUNK`] particles) first byte in it and each particle's first byte from its chunk's.
    gaps: Vec<u8>,
    gap_chunk: Vec<usize>,
    gap_start: Vec<u32>,
    format: ListFormat,
    /// The format the next builds use where it fits (tests, benchmarks; `DELTASPH_LIST`).
    forced: Option<ListFormat>,
    radius: Real,
    skin: Real,
    /// The grid of the build, and the positions the list was built from in its cell order, one
    /// axis after another (the candidates' coordinates of the build, and the reference of the
    /// skin check).
    grid: Option<CellGrid<D>>,
    sorted: Vec<Real>,
    /// Scratch of [`Self::covers`]: per build cell, the mean displacement and the largest
    /// deviation from it (negative for an empty cell).
    cell_motion: Vec<(Vector<D>, Real)>,
    /// A number no other build of any list in this process has (0: never built).
    build_id: u64,
}

/// How a [`NeighborList`] stores its entries. Every format holds the same neighbours in the same
/// order (tested), so the passes give the same bits over any of them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ListFormat {
    /// 16-bit offsets from a per-particle base: where the indices of every particle's
    /// candidates span < 2¹⁶ (2 bytes per pair).
    #[default]
    Narrow,
    /// 16-bit entries: the candidate's row of cells (4 bits) and its offset (12 bits) from the
    /// smallest index of that row, 3^(D−1) bases per particle: where every row's candidates
    /// span < 2¹² indices (2 bytes per pair, 36 bytes per particle in 3D).
    Rows,
    /// Absolute 32-bit indices: always fits (4 bytes per pair).
    Wide,
    /// The differences of consecutive entries coded in nibbles ([`GapStream`]): one nibble for
    /// a step of 1–15 (~90% of the entries of a cell-sorted cloud), 5 for up to 2¹⁶, 13 for any
    /// other index: ~0.7 bytes per pair in 3D (`neighbour_list = "compact"`), decoded by the
    /// passes particle by particle (slower passes).
    Gaps,
}

impl ListFormat {
    /// The format `DELTASPH_LIST=narrow|rows|wide|gaps` asks for, if any (read once).
    pub fn from_env() -> Option<ListFormat> {
        static F: std::sync::OnceLock<Option<ListFormat>> = std::sync::OnceLock::new();
        *F.get_or_init(|| match std::env::var("DELTASPH_LIST").ok().as_deref() {
            Some("narrow") => Some(ListFormat::Narrow),
            Some("rows") => Some(ListFormat::Rows),
            Some("wide") => Some(ListFormat::Wide),
            Some("gaps") => Some(ListFormat::Gaps),
            _ => None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            ListFormat::Narrow => "narrow",
            ListFormat::Rows => "rows",
            ListFormat::Wide => "wide",
            ListFormat::Gaps => "gaps",
        }
    }
}

/// Bits of a [`ListFormat::Rows`] entry that hold the offset from the row's base.
const ROW_SHIFT: u32 = 12;
const ROW_MASK: u16 = (1 << ROW_SHIFT) - 1;

/// Rows of candidate cells per particle: 3^(D−1).
const fn rows_of(d: usize) -> usize {
    3usize.pow(d as u32 - 1)
}

/// The source of [`NeighborList::build_id`].
static BUILDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

const CHUNK: usize = 256;

/// The verdict of one rank's part of [`NeighborList::covers_in`].
enum Covers {
    /// By the global largest displacement (the same on every rank).
    Decided(bool),
    /// By this rank's cells (to be combined over the ranks).
    Cells(bool),
}

impl<const D: usize> NeighborList<D> {
    /// All ordered pairs (i, j ≠ i) with |r_i − r_j| < `cutoff + skin`.
    pub fn build(pos: &[Vector<D>], cutoff: Real, skin: Real) -> Result<Self, GridError> {
        let mut nl = Self::default();
        nl.rebuild(pos, cutoff, skin)?;
        Ok(nl)
    }

    /// Rebuild in place, reusing the allocations. Two sweeps over the candidate rows of the
    /// grid, both over positions copied into cell order (contiguous, vectorizable): the first
    /// counts each particle's neighbours (so the list is allocated at its exact size), the second
    /// writes them, in parallel, into disjoint slices. Each particle's neighbours are in a fixed
    /// order: those inside `cutoff` first, then the skin shell, each part in sweep order (cell
    /// rows in increasing order, cell order within a row): the same list for any thread count
    /// and SIMD level.
    pub fn rebuild(
        &mut self,
        pos: &[Vector<D>],
        cutoff: Real,
        skin: Real,
    ) -> Result<(), GridError> {
        self.rebuild_at(crate::simd::Level::detect(), pos, cutoff, skin)
    }

    /// [`Self::rebuild`] with the sweeps compiled for `level` (the baseline if this CPU lacks
    /// it); every level gives the same list (tested).
    pub fn rebuild_at(
        &mut self,
        level: crate::simd::Level,
        pos: &[Vector<D>],
        cutoff: Real,
        skin: Real,
    ) -> Result<(), GridError> {
        let frame = Frame::local(pos, cutoff + skin)?;
        self.rebuild_in(level, pos, cutoff, skin, &frame, None)
    }

    /// [`Self::rebuild_at`] in the cells of `frame` (of edge ≥ cutoff + skin), with the
    /// candidates of a cell in the order of `keys` where given ([`CellGrid::rebuild_in`]).
    pub fn rebuild_in(
        &mut self,
        level: crate::simd::Level,
        pos: &[Vector<D>],
        cutoff: Real,
        skin: Real,
        frame: &Frame<D>,
        keys: Option<&[u64]>,
    ) -> Result<(), GridError> {
        let radius = cutoff + skin;
        let mut grid = self.grid.take().unwrap_or_else(CellGrid::empty);
        grid.rebuild_in(pos, frame, keys);
        let r2max = radius * radius;
        let n = pos.len();
        self.sorted.resize(D * n, 0.0);
        {
            let (order, sorted) = (&grid.order, &mut self.sorted);
            for (k, axis) in sorted.chunks_mut(n.max(1)).enumerate().take(D) {
                axis.par_chunks_mut(4096)
                    .zip(order.par_chunks(4096))
                    .for_each(|(a, o)| {
                        for (x, &o) in a.iter_mut().zip(o) {
                            *x = pos[o as usize][k];
                        }
                    });
            }
        }
        let sorted = &self.sorted;
        let g = &grid;
        // 1. counts
        let avx2 =
            level == crate::simd::Level::Avx2 && crate::simd::Level::available().contains(&level);
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        self.base.clear();
        self.base.resize(n, 0);
        let (span, row_span) = self.offsets[1..]
            .par_chunks_mut(CHUNK)
            .zip(self.base.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (counts, bases))| {
                let args = (g, sorted.as_slice(), pos, r2max, c * CHUNK);
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: Level::Avx2 is detected only on CPUs with AVX2
                    return unsafe { count_chunk_avx2(args, counts, bases) };
                }
                count_chunk(args, counts, bases)
            })
            .reduce(|| (0, 0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
        for i in 0..n {
            self.offsets[i + 1] += self.offsets[i];
        }
        let offsets = &self.offsets;
        let fits = |f: ListFormat| match f {
            ListFormat::Narrow => span <= u16::MAX as u32,
            ListFormat::Rows => row_span <= ROW_MASK as u32 && rows_of(D) <= 16,
            ListFormat::Wide => true,
            // every particle's start addressable by a u32 from its chunk's (≤ 6.5 bytes per
            // entry, 1 of padding per particle)
            ListFormat::Gaps => (0..n.div_ceil(CHUNK)).all(|c| {
                let (s, e) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
                7 * (offsets[e] - offsets[s]) + (e - s) <= u32::MAX as usize
            }),
        };
        // the forced format where it fits, else the most compact of the fast ones that does
        let format = match self.forced.or_else(ListFormat::from_env) {
            Some(f) if fits(f) => f,
            _ => [ListFormat::Narrow, ListFormat::Rows, ListFormat::Wide]
                .into_iter()
                .find(|&f| fits(f))
                .expect("the wide format always fits"),
        };
        // 2. fill, into the format chosen (the others' memory is released)
        let total = self.offsets[n];
        let sweep = (g, sorted.as_slice(), pos, r2max);
        let cut2 = cutoff * cutoff;
        match format {
            ListFormat::Narrow => {
                self.indices = Vec::new();
                self.row_base = Vec::new();
                (self.gaps, self.gap_chunk, self.gap_start) = Default::default();
                let entries = (&self.offsets[..], &self.base[..], None);
                fill_all(&mut self.narrow, total, entries, sweep, cut2, avx2);
            }
            ListFormat::Rows => {
                self.indices = Vec::new();
                (self.gaps, self.gap_chunk, self.gap_start) = Default::default();
                self.row_base.clear();
                self.row_base.resize(n * rows_of(D), 0);
                let entries = (
                    &self.offsets[..],
                    &self.base[..],
                    Some(&mut self.row_base[..]),
                );
                fill_all(&mut self.narrow, total, entries, sweep, cut2, avx2);
            }
            ListFormat::Wide => {
                self.narrow = Vec::new();
                self.row_base = Vec::new();
                (self.gaps, self.gap_chunk, self.gap_start) = Default::default();
                self.base.iter_mut().for_each(|b| *b = 0);
                let entries = (&self.offsets[..], &self.base[..], None);
                fill_all(&mut self.indices, total, entries, sweep, cut2, avx2);
            }
            ListFormat::Gaps => {
                self.narrow = Vec::new();
                self.indices = Vec::new();
                self.row_base = Vec::new();
                // (the per-particle bases serve the narrow format only)
                self.base = Vec::new();
                let sink = (&mut self.gaps, &mut self.gap_chunk, &mut self.gap_start);
                fill_gaps(sink, &self.offsets, sweep, cut2, avx2);
            }
        }
        self.format = format;
        self.radius = radius;
        self.skin = skin;
        self.grid = Some(grid);
        self.build_id = BUILDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    /// The identity of this build (a list rebuilt, or another list, has another; a clone has
    /// the same): what a cache of per-list data compares.
    pub fn build_id(&self) -> u64 {
        self.build_id
    }

    /// The largest displacement from the build positions with which [`Self::covers`] can still
    /// accept the list: (cutoff + 2·skin)/2 (its test 2; a coherent motion may take a particle
    /// that far while its neighbours follow).
    pub fn max_displacement(&self) -> Real {
        0.5 * (self.radius + self.skin)
    }

    /// Neighbours of particle `i` (candidates within `cutoff + skin` at build time).
    #[inline(always)]
    pub fn of(&self, i: usize) -> Neighbours<'_> {
        let r = self.offsets[i]..self.offsets[i + 1];
        match self.format {
            ListFormat::Narrow => Neighbours::Narrow {
                base: self.base[i],
                list: &self.narrow[r],
            },
            ListFormat::Rows => {
                let rows = rows_of(D);
                Neighbours::Rows {
                    bases: &self.row_base[i * rows..(i + 1) * rows],
                    list: &self.narrow[r],
                }
            }
            ListFormat::Wide => Neighbours::Wide(&self.indices[r]),
            ListFormat::Gaps => Neighbours::Gaps {
                stream: GapStream::new(
                    &self.gaps[self.gap_chunk[i / CHUNK] + self.gap_start[i] as usize..],
                ),
                len: r.len(),
            },
        }
    }

    /// True if the list is stored as 16-bit offsets from one base per particle.
    pub fn is_narrow(&self) -> bool {
        self.format == ListFormat::Narrow
    }

    /// How the list is stored.
    pub fn format(&self) -> ListFormat {
        self.format
    }

    /// Store the next builds in `format` where it fits (else in the most compact format that
    /// does); `None`: the most compact (or `DELTASPH_LIST`'s). For tests and benchmarks: every
    /// format holds the same list.
    pub fn force_format(&mut self, format: Option<ListFormat>) {
        self.forced = format;
    }

    /// The format [`Self::force_format`] asked for.
    pub fn forced_format(&self) -> Option<ListFormat> {
        self.forced
    }

    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of stored (ordered) pairs.
    pub fn pairs(&self) -> usize {
        self.offsets.last().copied().unwrap_or(0)
    }

    /// [`Self::build_positions`] read in place, without the copy (24 bytes per particle in 3D):
    /// straight from the build's cell-ordered copy where the grid order is the identity (a
    /// list built right after the sort), else through the inverse order (4 bytes per
    /// particle).
    pub fn build_positions_view(&self) -> BuildPositions<'_, D> {
        let Some(g) = &self.grid else {
            return BuildPositions::Owned(Vec::new());
        };
        let n = g.order().len();
        let identity = g
            .order()
            .par_iter()
            .enumerate()
            .all(|(m, &o)| o as usize == m);
        let slot = (!identity).then(|| {
            let mut slot = vec![0u32; n];
            for (m, &o) in g.order().iter().enumerate() {
                slot[o as usize] = m as u32;
            }
            slot
        });
        BuildPositions::Sorted {
            sorted: &self.sorted[..D * n],
            n,
            slot,
        }
    }

    /// The positions the list was built from, in particle order (empty before the first
    /// build): rebuilding from them gives the same list (a resumed run does).
    pub fn build_positions(&self) -> Vec<Vector<D>> {
        let Some(g) = &self.grid else {
            return Vec::new();
        };
        let n = g.order().len();
        let mut out = vec![Vector::ZERO; n];
        for (m, &o) in g.order().iter().enumerate() {
            for k in 0..D {
                out[o as usize][k] = self.sorted[k * n + m];
            }
        }
        out
    }

    /// True if the list still contains every pair closer than the cutoff for positions `pos`.
    ///
    /// With Δ_i the displacement since the build, a pair missing from the list was at least
    /// R = cutoff + skin apart, so it is still farther than the cutoff if |Δ_i − Δ_j| ≤ skin.
    /// Checked conservatively, in O(N + cells):
    /// 1. if every |Δ_i| ≤ skin/2, yes (the classic Verlet test);
    /// 2. pairs whose build cells are ≥ 3 cells apart (Chebyshev) were ≥ 2R apart: they need
    ///    |Δ_i − Δ_j| ≤ 2R − cutoff, implied by 2 max|Δ| ≤ 2R − cutoff;
    /// 3. pairs in cells a, b at most 2 apart: |Δ_i − Δ_j| ≤ e_a + e_b + |Δ̄_a − Δ̄_b|, with
    ///    Δ̄_c the mean displacement of cell c and e_c the largest deviation from it.
    ///
    /// So a smooth flow (a rotating or deforming drop, a translating patch) keeps its list for
    /// many steps even where particles move fast, as long as neighbours move alike.
    pub fn covers(&mut self, pos: &[Vector<D>]) -> bool {
        self.covers_in(pos, crate::comm::Scope::alone(pos.len()))
    }

    /// [`Self::covers`] in a distributed run (collective): true on every rank if the lists of
    /// all ranks cover all owned particles, decided exactly as [`Self::covers`] decides for all
    /// particles in one process. Each rank tests the cells that hold an owned particle, against
    /// cells of the list's grid up to 2 away: the halo must hold those cells whole.
    pub fn covers_in(&mut self, pos: &[Vector<D>], scope: crate::comm::Scope<'_>) -> bool {
        self.covers_ahead_in(pos, None, scope)
    }

    /// [`Self::covers_in`] for the positions `pos + τ·vel` where `ahead` = (vel, τ) is given
    /// (the positions a step of τ would reach at constant velocity; `pos` itself for `None`).
    pub fn covers_ahead_in(
        &mut self,
        pos: &[Vector<D>],
        ahead: Option<(&[Vector<D>], Real)>,
        scope: crate::comm::Scope<'_>,
    ) -> bool {
        let local = self.covers_local(pos, ahead, scope);
        match local {
            Covers::Decided(v) => v,
            Covers::Cells(v) => !scope.comm.any(!v),
        }
    }

    fn covers_local(
        &mut self,
        pos: &[Vector<D>],
        ahead: Option<(&[Vector<D>], Real)>,
        scope: crate::comm::Scope<'_>,
    ) -> Covers {
        let alone = scope.comm.size() == 1;
        let ready = match self.grid.as_ref() {
            Some(g) => {
                g.order.len() == pos.len() && ahead.is_none_or(|(v, _)| v.len() == pos.len())
            }
            None => false,
        };
        let Some(grid) = self.grid.as_ref().filter(|_| ready) else {
            // (the other ranks learn it from the same collective as the displacements)
            let mut v = [1.0, 0.0];
            scope.comm.max(&mut v);
            return Covers::Decided(false);
        };
        let n = grid.order.len();
        let owned = scope.owned.min(n) as u32;
        let sorted = &self.sorted;
        // displacement since the build of the particle in slot m of the cell order
        let disp = |m: usize| {
            let i = grid.order[m] as usize;
            let mut d = match ahead {
                None => pos[i],
                Some((vel, tau)) => pos[i] + vel[i] * tau,
            };
            for k in 0..D {
                d[k] -= sorted[k * n + m];
            }
            d
        };
        // a hair of margin for the rounding of the sums below
        let skin = self.skin * (1.0 - 1e-9);
        // [a rank's list is not ready (1) or is (0), the largest squared displacement]: one
        // collective
        let mut v = [
            0.0,
            (0..n)
                .into_par_iter()
                .filter(|&m| grid.order[m] < owned)
                .map(|m| disp(m).norm2())
                .reduce(|| 0.0, Real::max),
        ];
        scope.comm.max(&mut v);
        if v[0] > 0.0 {
            return Covers::Decided(false);
        }
        let max2 = v[1];
        if !max2.is_finite() {
            return Covers::Decided(false);
        }
        if 4.0 * max2 <= skin * skin {
            return Covers::Decided(true);
        }
        let far = 2.0 * self.radius - (self.radius - self.skin);
        if 4.0 * max2 > far * far * (1.0 - 1e-9) {
            return Covers::Decided(false);
        }
        // per-cell mean displacement and largest deviation from it
        let ncells = grid.cell_start.len() - 1;
        self.cell_motion.clear();
        self.cell_motion.resize(ncells, (Vector::ZERO, -1.0));
        self.cell_motion
            .par_chunks_mut(1024)
            .enumerate()
            .for_each(|(b, cells)| {
                for (k, cm) in cells.iter_mut().enumerate() {
                    let c = b * 1024 + k;
                    let (s, e) = (grid.cell_start[c] as usize, grid.cell_start[c + 1] as usize);
                    if s == e {
                        continue;
                    }
                    let mut mean = Vector::<D>::ZERO;
                    for m in s..e {
                        mean += disp(m);
                    }
                    mean = mean * (1.0 / (e - s) as Real);
                    let mut dev2: Real = 0.0;
                    for m in s..e {
                        dev2 = dev2.max((disp(m) - mean).norm2());
                    }
                    *cm = (mean, dev2.sqrt());
                }
            });
        let dims = grid.dims;
        let motion = &self.cell_motion;
        let n_off = 5usize.pow(D as u32);
        // (a rank tests the cells holding one of its particles; one process, every cell)
        let tested = |a: usize| {
            alone || {
                let (s, e) = (grid.cell_start[a] as usize, grid.cell_start[a + 1] as usize);
                grid.order[s..e].iter().any(|&i| i < owned)
            }
        };
        Covers::Cells((0..ncells).into_par_iter().all(|a| {
            let (ma, ea) = motion[a];
            if ea < 0.0 || !tested(a) {
                return true;
            }
            let coords = grid.coords(a);
            'cells: for o in 0..n_off {
                let mut idx = 0usize;
                let mut oo = o;
                let mut stride = 1usize;
                for k in 0..D {
                    let ck = coords[k] as isize + (oo % 5) as isize - 2;
                    oo /= 5;
                    if ck < 0 || ck >= dims[k] as isize {
                        continue 'cells;
                    }
                    idx += ck as usize * stride;
                    stride *= dims[k];
                }
                let (mb, eb) = motion[idx];
                if eb >= 0.0 && ea + eb + (ma - mb).norm() > skin {
                    return false;
                }
            }
            true
        }))
    }

    /// Heap bytes held by the list (and its build scratch).
    pub fn heap_bytes(&self) -> usize {
        self.offsets.capacity() * std::mem::size_of::<usize>()
            + self.indices.capacity() * 4
            + self.narrow.capacity() * 2
            + self.base.capacity() * 4
            + self.row_base.capacity() * 4
            + self.gaps.capacity()
            + self.gap_chunk.capacity() * std::mem::size_of::<usize>()
            + self.gap_start.capacity() * 4
            + self.sorted.capacity() * std::mem::size_of::<Real>()
            + self.cell_motion.capacity() * std::mem::size_of::<(Vector<D>, Real)>()
            + self.grid.as_ref().map_or(0, |g| g.heap_bytes())
    }
}

/// The positions a list was built from, in particle order ([`NeighborList::build_positions_view`]).
pub enum BuildPositions<'a, const D: usize> {
    /// A copy.
    Owned(Vec<Vector<D>>),
    /// The build's copy in cell order (axis by axis), with the slot of each particle in it
    /// (None: particle i in slot i).
    Sorted {
        sorted: &'a [Real],
        n: usize,
        slot: Option<Vec<u32>>,
    },
}

impl<const D: usize> BuildPositions<'_, D> {
    pub fn len(&self) -> usize {
        match self {
            BuildPositions::Owned(v) => v.len(),
            BuildPositions::Sorted { n, .. } => *n,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The build position of particle `i`.
    #[inline]
    pub fn get(&self, i: usize) -> Vector<D> {
        match self {
            BuildPositions::Owned(v) => v[i],
            BuildPositions::Sorted { sorted, n, slot } => {
                let m = slot.as_ref().map_or(i, |s| s[i] as usize);
                Vector(std::array::from_fn(|k| sorted[k * n + m]))
            }
        }
    }
}

/// What a build sweep over a chunk of particles reads: the grid, the sorted positions, the
/// positions, the squared radius and the chunk's first particle.
type SweepArgs<'a, const D: usize> = (&'a CellGrid<D>, &'a [Real], &'a [Vector<D>], Real, usize);

/// Neighbour counts of the particles `start..start + counts.len()`, and each one's base: the
/// smallest index among itself and its candidates. Returns the largest span of indices (from
/// the base to the largest candidate) in the chunk, and the largest span within one row of
/// cells (that [`ListFormat::Rows`] needs).
#[inline(always)]
fn count_chunk<const D: usize>(
    (g, sorted, pos, r2max, start): SweepArgs<'_, D>,
    counts: &mut [usize],
    bases: &mut [u32],
) -> (u32, u32) {
    let n = pos.len();
    let (mut span, mut row_span) = (0u32, 0u32);
    for (m, (cnt, base)) in counts.iter_mut().zip(bases.iter_mut()).enumerate() {
        let i = start + m;
        let pi = pos[i];
        let mut total = 0usize;
        let (mut lo, mut hi) = (i as u32, i as u32);
        g.for_each_row(i, |s, e| {
            total += count_inside::<D>(sorted, n, s, e, pi, r2max);
            let (mut rlo, mut rhi) = (u32::MAX, 0u32);
            for &j in &g.order[s..e] {
                rlo = rlo.min(j);
                rhi = rhi.max(j);
            }
            lo = lo.min(rlo);
            hi = hi.max(rhi);
            row_span = row_span.max(rhi - rlo);
        });
        *cnt = total - 1; // i itself is inside its own cell range
        *base = lo;
        span = span.max(hi - lo);
    }
    (span, row_span)
}

/// The base of a row of candidates in [`ListFormat::Rows`]: the smallest index in it.
#[inline(always)]
fn row_base_of(order: &[u32]) -> u32 {
    order.iter().copied().fold(u32::MAX, u32::min)
}

/// The list entry types: absolute `u32` indices or `u16` offsets from the particle's (or the
/// row's) base, with the row's tag (`o << ROW_SHIFT`, [`ListFormat::Rows`]; 0 otherwise).
trait Entry: Copy + Default + Send + Sync {
    const WIDE: bool;
    fn from(j: u32, base: u32, tag: u32) -> Self;
}

impl Entry for u32 {
    const WIDE: bool = true;
    #[inline(always)]
    fn from(j: u32, _base: u32, _tag: u32) -> Self {
        j
    }
}

impl Entry for u16 {
    const WIDE: bool = false;
    #[inline(always)]
    fn from(j: u32, base: u32, tag: u32) -> Self {
        ((j - base) | tag) as u16
    }
}

/// What the fill sweeps read besides the chunk: grid, sorted positions, positions, R².
type Sweep<'a, const D: usize> = (&'a CellGrid<D>, &'a [Real], &'a [Vector<D>], Real);

/// Where the entries of a build go: the offsets, the per-particle bases, and the row bases
/// to fill where the list is [`ListFormat::Rows`].
type Entries<'a> = (&'a [usize], &'a [u32], Option<&'a mut [u32]>);

/// Size `list` to `total` entries and fill it in parallel, chunk by chunk (with the AVX2 sweep
/// if `avx2`, which the caller has checked the CPU has).
fn fill_all<const D: usize, T: Entry>(
    list: &mut Vec<T>,
    total: usize,
    (offsets, base, rows): Entries<'_>,
    (g, sorted, pos, r2max): Sweep<'_, D>,
    cutoff2: Real,
    avx2: bool,
) {
    let n = base.len();
    list.clear();
    list.reserve_exact(total);
    list.resize(total, T::default());
    let per = rows_of(D);
    // per chunk: its first particle, its entries, its row bases
    type Slice<'s, T> = (usize, &'s mut [T], Option<&'s mut [u32]>);
    let mut slices: Vec<Slice<'_, T>> = Vec::with_capacity(n.div_ceil(CHUNK));
    let mut rest: &mut [T] = list;
    let mut rows_rest = rows;
    for c in 0..n.div_ceil(CHUNK) {
        let (s, e) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        let (head, tail) = rest.split_at_mut(offsets[e] - offsets[s]);
        let rb = rows_rest.take().map(|r| {
            let (h, t) = r.split_at_mut((e - s) * per);
            rows_rest = Some(t);
            h
        });
        slices.push((s, head, rb));
        rest = tail;
    }
    slices.into_par_iter().for_each(|(s0, out, rb)| {
        let e0 = (s0 + CHUNK).min(n);
        let (args, b) = ((g, sorted, pos, r2max, s0), &base[s0..e0]);
        let seg = Segments {
            offsets: &offsets[s0..=e0],
            cutoff2,
        };
        fill_chunk_at(avx2, args, seg, out, b, rb);
    });
}

/// [`fill_chunk`], with the AVX2 sweep if `avx2` (which the caller has checked the CPU has).
#[inline(always)]
fn fill_chunk_at<const D: usize, T: Entry>(
    avx2: bool,
    args: SweepArgs<'_, D>,
    seg: Segments<'_>,
    out: &mut [T],
    bases: &[u32],
    rows: Option<&mut [u32]>,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller passes avx2 only on CPUs with AVX2
        unsafe { fill_chunk_avx2(args, seg, out, bases, rows) };
        return;
    }
    let _ = avx2;
    fill_chunk(args, seg, out, bases, rows);
}

/// Fill the [`ListFormat::Gaps`] stream: batches of chunks are swept in parallel, each chunk's
/// neighbours as absolute indices into a scratch (the sweeps of the other formats, so the same
/// entries in the same order) and coded into its own scratch, then appended in chunk order to
/// the one stream (reused from build to build: no second copy of the list is ever held).
fn fill_gaps<const D: usize>(
    (stream, chunk_base, starts): (&mut Vec<u8>, &mut Vec<usize>, &mut Vec<u32>),
    offsets: &[usize],
    (g, sorted, pos, r2max): Sweep<'_, D>,
    cutoff2: Real,
    avx2: bool,
) {
    /// Chunks coded before they are appended (a few MB of scratch).
    const BATCH: usize = 64;
    let n = offsets.len() - 1;
    let nc = n.div_ceil(CHUNK);
    stream.clear();
    // room for ~0.75 bytes per entry (a cell-sorted 3D cloud needs ~0.7); more grows it
    stream.reserve(offsets[n] * 3 / 4 + n);
    starts.clear();
    starts.resize(n, 0);
    chunk_base.clear();
    chunk_base.reserve_exact(nc);
    let zero = [0u32; CHUNK];
    let mut coded: Vec<Vec<u8>> = Vec::new();
    for b0 in (0..nc).step_by(BATCH) {
        let b1 = (b0 + BATCH).min(nc);
        coded.resize_with(b1 - b0, Vec::new);
        coded
            .par_iter_mut()
            .zip(starts[b0 * CHUNK..(b1 * CHUNK).min(n)].par_chunks_mut(CHUNK))
            .enumerate()
            .for_each_init(Vec::new, |abs, (k, (code, st))| {
                let (s0, e0) = ((b0 + k) * CHUNK, ((b0 + k + 1) * CHUNK).min(n));
                abs.clear();
                abs.resize(offsets[e0] - offsets[s0], 0u32);
                let seg = Segments {
                    offsets: &offsets[s0..=e0],
                    cutoff2,
                };
                let args = (g, sorted, pos, r2max, s0);
                fill_chunk_at(avx2, args, seg, abs, &zero[..e0 - s0], None);
                code.clear();
                for (m, st) in st.iter_mut().enumerate() {
                    *st = code.len() as u32;
                    let (a, b) = (
                        offsets[s0 + m] - offsets[s0],
                        offsets[s0 + m + 1] - offsets[s0],
                    );
                    encode_gaps(&abs[a..b], code);
                }
            });
        for code in &coded[..b1 - b0] {
            chunk_base.push(stream.len());
            stream.extend_from_slice(code);
        }
    }
}

/// Code the indices `js` of one particle ([`ListFormat::Gaps`]) as nibbles appended to `out`
/// from a fresh byte (low half of a byte first): with `prev` the previous index (initially
/// u32::MAX, so that the first step is j + 1, wrapping), the step d = j − prev is
/// - one nibble d for 1 ≤ d ≤ 15 (~90% of the entries of a cell-sorted 3D cloud);
/// - a 0 then d − 16 in 4 nibbles for 16 ≤ d < 16 + 0xffff;
/// - a 0, the 4 nibbles 0xffff, then j in 8 nibbles for any other (a step back, a far row).
pub fn encode_gaps(js: &[u32], out: &mut Vec<u8>) {
    let mut half = false;
    let mut put = |v: u32, k: u32| {
        for s in 0..k {
            let x = ((v >> (4 * s)) & 15) as u8;
            if half {
                *out.last_mut().expect("a half-filled byte") |= x << 4;
            } else {
                out.push(x);
            }
            half = !half;
        }
    };
    let mut prev = u32::MAX;
    for &j in js {
        let d = j.wrapping_sub(prev);
        if (1..=15).contains(&d) {
            put(d, 1);
        } else if (16..16 + 0xffff).contains(&d) {
            put(0, 1);
            put(d - 16, 4);
        } else {
            put(0, 1);
            put(0xffff, 4);
            put(j, 8);
        }
        prev = j;
    }
}

/// A reader of one particle's [`ListFormat::Gaps`] entries ([`encode_gaps`]).
#[derive(Clone, Copy, Debug)]
pub struct GapStream<'a> {
    bytes: &'a [u8],
    nib: usize,
    prev: u32,
}

impl<'a> GapStream<'a> {
    /// The stream whose first nibble is the low half of `bytes[0]`.
    pub fn new(bytes: &'a [u8]) -> Self {
        GapStream {
            bytes,
            nib: 0,
            prev: u32::MAX,
        }
    }

    #[inline(always)]
    fn nibbles(&mut self, k: usize) -> u32 {
        let mut v = 0;
        for s in 0..k {
            let b = self.bytes[self.nib >> 1];
            v |= (((b >> ((self.nib & 1) << 2)) & 15) as u32) << (4 * s);
            self.nib += 1;
        }
        v
    }

    /// The next four indices (the caller knows there are four more): at once where the next
    /// four nibbles are four small steps (the usual case), else one at a time.
    #[inline(always)]
    pub fn next4(&mut self) -> [u32; 4] {
        let at = self.nib >> 1;
        if let Some(w) = self.bytes.get(at..at + 4) {
            let w = u32::from_le_bytes([w[0], w[1], w[2], w[3]]) >> ((self.nib & 1) << 2);
            let q = w & 0xffff;
            // no nibble of q is 0 (the escape): four steps of 1–15
            if (q.wrapping_sub(0x1111) & !q & 0x8888) == 0 {
                let a0 = self.prev.wrapping_add(q & 15);
                let a1 = a0 + ((q >> 4) & 15);
                let a2 = a1 + ((q >> 8) & 15);
                let a3 = a2 + (q >> 12);
                self.prev = a3;
                self.nib += 4;
                return [a0, a1, a2, a3];
            }
        }
        [
            self.next_index(),
            self.next_index(),
            self.next_index(),
            self.next_index(),
        ]
    }

    /// The next index (the caller knows how many there are).
    #[inline(always)]
    pub fn next_index(&mut self) -> u32 {
        let v = self.nibbles(1);
        self.prev = if v != 0 {
            self.prev.wrapping_add(v)
        } else {
            let x = self.nibbles(4);
            if x != 0xffff {
                self.prev.wrapping_add(16 + x)
            } else {
                self.nibbles(8)
            }
        };
        self.prev
    }
}

/// The base and tag of row `o` (of the candidates `order[s..e]`) for particle `m` of a chunk:
/// the particle's base and no tag, or with row bases (`rows`, [`ListFormat::Rows`]) the row's
/// smallest index, recorded, and the row's number as the tag.
#[inline(always)]
fn row_entry<const D: usize>(
    rows: &mut Option<&mut [u32]>,
    m: usize,
    o: usize,
    base: u32,
    order: &[u32],
) -> (u32, u32) {
    match rows {
        Some(r) => {
            let b = row_base_of(order);
            r[m * rows_of(D) + o] = b;
            (b, (o as u32) << ROW_SHIFT)
        }
        None => (base, 0),
    }
}

/// Where each particle's neighbours of a chunk go, and the split of each: the neighbours inside
/// the cutoff (at the build positions) first, then the skin shell, each part in cell order. The
/// passes then meet the shell, which stays mostly outside the support until the next build, as
/// whole blocks of lanes they skip.
#[derive(Clone, Copy)]
struct Segments<'a> {
    /// Offsets of the chunk's particles (first = the chunk's start in the list).
    offsets: &'a [usize],
    cutoff2: Real,
}

impl Segments<'_> {
    /// Size the shell scratch for particle `m` of the chunk (with room for a 4-wide store).
    fn shell_for<T: Entry>(&self, m: usize, shell: &mut Vec<T>) {
        shell.clear();
        shell.resize(self.offsets[m + 1] - self.offsets[m] + 4, T::default());
    }

    /// Append the `ws` shell entries after the inside ones (cursor `w`) of particle `m`.
    fn finish<T: Entry>(&self, m: usize, out: &mut [T], w: &mut usize, shell: &[T], ws: usize) {
        out[*w..*w + ws].copy_from_slice(&shell[..ws]);
        *w += ws;
        debug_assert_eq!(*w, self.offsets[m + 1] - self.offsets[0]);
    }
}

/// The neighbours of particles `start..`, written one after another into `out` (sized by the
/// counting sweep).
#[inline(always)]
fn fill_chunk<const D: usize, T: Entry>(
    (g, sorted, pos, r2max, start): SweepArgs<'_, D>,
    seg: Segments<'_>,
    out: &mut [T],
    bases: &[u32],
    mut rows: Option<&mut [u32]>,
) {
    let n = pos.len();
    let order = &g.order;
    let mut w = 0usize;
    let mut shell = Vec::new();
    for i in start..(start + CHUNK).min(n) {
        let pi = pos[i];
        let base = bases[i - start];
        seg.shell_for(i - start, &mut shell);
        let mut ws = 0;
        g.for_each_row_numbered(i, |o, s, e| {
            let bt = row_entry::<D>(&mut rows, i - start, o, base, &order[s..e]);
            let cur = Cursors {
                out: &mut *out,
                w: &mut w,
                shell: &mut shell,
                ws: &mut ws,
            };
            fill_scalar(sorted, order, pi, i, bt, (r2max, seg.cutoff2), s..e, cur);
        });
        seg.finish(i - start, out, &mut w, &shell, ws);
    }
    debug_assert_eq!(w, out.len());
}

/// The write cursors of one particle: inside entries into `out` at `w`, shell entries into
/// `shell` at `ws`.
struct Cursors<'a, T> {
    out: &'a mut [T],
    w: &'a mut usize,
    shell: &'a mut [T],
    ws: &'a mut usize,
}

/// The neighbours of particle `i` among the slots `slots` of the cell order, written at the
/// cursors `c` (inside the cutoff: `r2.1`; in the list: `r2.0`) as entries of base and tag
/// `(base, tag)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fill_scalar<const D: usize, T: Entry>(
    sorted: &[Real],
    order: &[u32],
    pi: Vector<D>,
    i: usize,
    (base, tag): (u32, u32),
    (r2max, cut2): (Real, Real),
    slots: std::ops::Range<usize>,
    c: Cursors<'_, T>,
) {
    let n = order.len();
    for m in slots {
        let mut d2 = 0.0;
        for k in 0..D {
            let d = sorted[k * n + m] - pi[k];
            d2 += d * d;
        }
        // branch-free: always write the candidate at both cursors, advance the one it belongs
        // to, if any
        let j = order[m];
        let other = j as usize != i;
        let near = d2 < cut2;
        let inside = near & other;
        let shell = (d2 < r2max) & !near & other;
        let e = T::from(j, base, tag);
        if *c.w < c.out.len() {
            c.out[*c.w] = e;
        }
        *c.w += inside as usize;
        c.shell[*c.ws] = e;
        *c.ws += shell as usize;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn count_chunk_avx2<const D: usize>(
    args: SweepArgs<'_, D>,
    counts: &mut [usize],
    bases: &mut [u32],
) -> (u32, u32) {
    count_chunk(args, counts, bases)
}

/// Store the lanes of `js` (minus the base, with the tag) that `perm` lists, packed to the
/// front, at `at`.
///
/// # Safety
/// AVX2, and `at` has room for 4 entries.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn compact_store<T: Entry>(
    js: std::arch::x86_64::__m128i,
    (basev, tagv): (std::arch::x86_64::__m128i, std::arch::x86_64::__m128i),
    perm: &[i32; 4],
    at: *mut T,
) {
    use std::arch::x86_64::*;
    // SAFETY: see the function's contract
    unsafe {
        let perm = _mm_loadu_si128(perm.as_ptr() as *const __m128i);
        let packed = _mm_sub_epi32(
            _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(js), perm)),
            basev,
        );
        if T::WIDE {
            _mm_storeu_si128(at as *mut __m128i, packed);
        } else {
            // every candidate index is ≥ the base and within 2¹⁶ of it (or, with a tag,
            // within 2¹² of the row's base, so that the tag's bits are free)
            let p16 = _mm_packus_epi32(_mm_or_si128(packed, tagv), packed);
            _mm_storel_epi64(at as *mut __m128i, p16);
        }
    }
}

/// [`fill_chunk`] with AVX2: four candidates at a time, compacted with a permutation table
/// (the same distance test, so the same list).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn fill_chunk_avx2<const D: usize, T: Entry>(
    (g, sorted, pos, r2max, start): SweepArgs<'_, D>,
    seg: Segments<'_>,
    out: &mut [T],
    bases: &[u32],
    mut rows: Option<&mut [u32]>,
) {
    use std::arch::x86_64::*;
    // for each 4-bit mask, the lanes to keep, packed to the front
    const LUT: [[i32; 4]; 16] = {
        let mut t = [[0i32; 4]; 16];
        let mut m = 0;
        while m < 16 {
            let mut w = 0;
            let mut l = 0;
            while l < 4 {
                if m & (1 << l) != 0 {
                    t[m][w] = l;
                    w += 1;
                }
                l += 1;
            }
            m += 1;
        }
        t
    };
    let n = pos.len();
    let order = &g.order;
    let len = out.len();
    let r2v = _mm256_set1_pd(r2max);
    let c2v = _mm256_set1_pd(seg.cutoff2);
    let mut w = 0usize;
    let mut shell: Vec<T> = Vec::new();
    for i in start..(start + CHUNK).min(n) {
        let pi = pos[i];
        let base = bases[i - start];
        seg.shell_for(i - start, &mut shell);
        let mut ws = 0usize;
        let iv = _mm_set1_epi32(i as i32);
        let mut piv = [_mm256_setzero_pd(); D];
        for k in 0..D {
            piv[k] = _mm256_set1_pd(pi[k]);
        }
        g.for_each_row_numbered(i, |o, s, e| {
            let bt = row_entry::<D>(&mut rows, i - start, o, base, &order[s..e]);
            let bv = (_mm_set1_epi32(bt.0 as i32), _mm_set1_epi32(bt.1 as i32));
            let mut m = s;
            while m + 4 <= e && w + 4 <= len {
                // SAFETY: m + 4 <= e <= n and w + 4 <= len bound every access
                unsafe {
                    let mut d2 = _mm256_setzero_pd();
                    for k in 0..D {
                        let d =
                            _mm256_sub_pd(_mm256_loadu_pd(sorted.as_ptr().add(k * n + m)), piv[k]);
                        d2 = if k == 0 {
                            _mm256_mul_pd(d, d)
                        } else {
                            _mm256_add_pd(d2, _mm256_mul_pd(d, d))
                        };
                    }
                    let near = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, r2v));
                    let inner = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, c2v));
                    let js = _mm_loadu_si128(order.as_ptr().add(m) as *const __m128i);
                    let me = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(js, iv)));
                    let keep_in = (inner & !me) as usize;
                    let keep_shell = (near & !inner & !me) as usize;
                    compact_store(js, bv, &LUT[keep_in], out.as_mut_ptr().add(w));
                    w += keep_in.count_ones() as usize;
                    // the shell scratch has 4 slots more than the particle's neighbours
                    compact_store(js, bv, &LUT[keep_shell], shell.as_mut_ptr().add(ws));
                    ws += keep_shell.count_ones() as usize;
                }
                m += 4;
            }
            let cur = Cursors {
                out: &mut *out,
                w: &mut w,
                shell: &mut shell,
                ws: &mut ws,
            };
            fill_scalar(sorted, order, pi, i, bt, (r2max, seg.cutoff2), m..e, cur);
        });
        seg.finish(i - start, out, &mut w, &shell, ws);
    }
    debug_assert_eq!(w, out.len());
}

/// The neighbours of one particle, as stored: see [`NeighborList::of`].
#[derive(Clone, Copy, Debug)]
pub enum Neighbours<'a> {
    /// Index = `base` + offset.
    Narrow {
        base: u32,
        list: &'a [u16],
    },
    /// Index = `bases[e >> 12]` + `e & 0xfff` ([`ListFormat::Rows`]).
    Rows {
        bases: &'a [u32],
        list: &'a [u16],
    },
    Wide(&'a [u32]),
    /// `len` indices coded as steps ([`ListFormat::Gaps`]): read in order.
    Gaps {
        stream: GapStream<'a>,
        len: usize,
    },
}

impl<'a> Neighbours<'a> {
    pub fn len(&self) -> usize {
        match self {
            Neighbours::Narrow { list, .. } | Neighbours::Rows { list, .. } => list.len(),
            Neighbours::Wide(l) => l.len(),
            Neighbours::Gaps { len, .. } => *len,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The k-th neighbour's index (for [`ListFormat::Gaps`] by decoding the k before it:
    /// iterate instead).
    #[inline(always)]
    pub fn get(&self, k: usize) -> u32 {
        match self {
            Neighbours::Narrow { base, list } => base + list[k] as u32,
            Neighbours::Rows { bases, list } => row_index(bases, list[k]),
            Neighbours::Wide(l) => l[k],
            Neighbours::Gaps { stream, len } => {
                assert!(k < *len, "neighbour {k} of {len}");
                let mut s = *stream;
                (0..k).for_each(|_| {
                    s.next_index();
                });
                s.next_index()
            }
        }
    }

    pub fn contains(&self, j: u32) -> bool {
        self.into_iter().any(|x| x == j)
    }

    pub fn to_vec(&self) -> Vec<u32> {
        self.into_iter().collect()
    }
}

impl<'a> IntoIterator for Neighbours<'a> {
    type Item = u32;
    type IntoIter = NeighboursIter<'a>;
    fn into_iter(self) -> NeighboursIter<'a> {
        NeighboursIter { nb: self, k: 0 }
    }
}

impl<'a> IntoIterator for &Neighbours<'a> {
    type Item = u32;
    type IntoIter = NeighboursIter<'a>;
    fn into_iter(self) -> NeighboursIter<'a> {
        NeighboursIter { nb: *self, k: 0 }
    }
}

/// The index a [`ListFormat::Rows`] entry stands for.
#[inline(always)]
pub fn row_index(bases: &[u32], e: u16) -> u32 {
    bases[(e >> ROW_SHIFT) as usize] + (e & ROW_MASK) as u32
}

/// Iterator over [`Neighbours`].
pub struct NeighboursIter<'a> {
    nb: Neighbours<'a>,
    k: usize,
}

impl Iterator for NeighboursIter<'_> {
    type Item = u32;
    #[inline(always)]
    fn next(&mut self) -> Option<u32> {
        if self.k < self.nb.len() {
            self.k += 1;
            Some(match &mut self.nb {
                Neighbours::Gaps { stream, .. } => stream.next_index(),
                nb => nb.get(self.k - 1),
            })
        } else {
            None
        }
    }
}

/// Number of slots m in `s..e` whose sorted position is closer than √r2max to `pi`
/// (branch-free, so it vectorizes; the same test as the fill sweep).
#[inline(always)]
fn count_inside<const D: usize>(
    sorted: &[Real],
    n: usize,
    s: usize,
    e: usize,
    pi: Vector<D>,
    r2max: Real,
) -> usize {
    let mut c = 0usize;
    for m in s..e {
        let mut d2 = 0.0;
        for k in 0..D {
            let d = sorted[k * n + m] - pi[k];
            d2 += d * d;
        }
        c += (d2 < r2max) as usize;
    }
    c
}

/// O(N²) reference: for each i, the sorted indices j ≠ i with |r_i − r_j| < radius.
pub fn brute_force_pairs<const D: usize>(pos: &[Vector<D>], radius: Real) -> Vec<Vec<u32>> {
    let r2 = radius * radius;
    (0..pos.len())
        .map(|i| {
            (0..pos.len())
                .filter(|&j| j != i && (pos[j] - pos[i]).norm2() < r2)
                .map(|j| j as u32)
                .collect()
        })
        .collect()
}
