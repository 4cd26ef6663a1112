//! The cells: [`Frame`] (the cells of a bounding box, local or global) and [`CellGrid`] (a counting
//! sort by cell, cells ordered by index or by a global key).

use super::*;
/// Particles binned into cells by a counting sort.
#[derive(Clone, Debug)]
pub struct CellGrid<const D: usize> {
    pub(super) origin: Vector<D>,
    pub(super) inv_cell: Real,
    pub(super) dims: [usize; D],
    /// `cell_start[c]..cell_start[c+1]` indexes `order` for the particles of cell `c`.
    pub(super) cell_start: Vec<u32>,
    /// Particle indices sorted by cell (stable: by index within a cell).
    pub(super) order: Vec<u32>,
    /// Cell of each particle.
    pub(super) cell_of: Vec<u32>,
}

/// Error when the particle cloud cannot be binned (non-finite coordinates or an absurd extent).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// A position is NaN or infinite.
    #[error("particle {index} has a non-finite position")]
    NonFinite {
        /// The index of the first such particle in the arrays binned.
        index: usize,
    },
    /// The cloud needs more than 16 cells per particle (plus 4096), even binned over its bulk
    /// with the outliers clamped into the edge cells: particles have escaped.
    #[error(
        "the particle cloud spans {cells:.3e} cells for {particles} particles: particles have \
         escaped far from the fluid"
    )]
    TooManyCells {
        /// The number of cells the bounding box would need.
        cells: f64,
        /// The number of particles binned.
        particles: usize,
    },
    /// A collective build failed on another rank (which reports the particle).
    #[error("another rank found a non-finite position")]
    Elsewhere,
}

/// The cells of a grid: origin, cell size and counts per axis. In one process the frame of the
/// particles' bounding box; in a distributed run the frame of the global bounding box, the same
/// on every rank ([`Frame::global`]), so that a particle is in the same cell on every rank.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<const D: usize> {
    /// The lower corner of cell 0 (m).
    pub origin: Vector<D>,
    /// The inverse of the cells' edge (1/m).
    pub inv_cell: Real,
    /// The number of cells along each axis.
    pub dims: [usize; D],
    /// The total number of cells, the product of `dims`.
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
pub(super) fn bounding_box<const D: usize>(pos: &[Vector<D>]) -> (Vector<D>, Vector<D>) {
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
    pub(super) fn coords(&self, c: usize) -> [usize; D] {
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

    /// The lower corner of cell 0 (m).
    pub fn origin(&self) -> Vector<D> {
        self.origin
    }

    /// The cells' edge (m).
    pub fn cell_size(&self) -> Real {
        1.0 / self.inv_cell
    }
}
