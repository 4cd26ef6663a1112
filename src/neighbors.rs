//! Sorted cell-list neighbour search.
//!
//! [`CellGrid`] bins particles into cubic cells of edge ≥ the search radius with a counting sort,
//! so every neighbour of a particle lies in its own or an adjacent cell. The sort order is also used
//! to re-order the particle arrays for memory locality ([`crate::particles::Particles::permute`]).
//!
//! [`NeighborList`] is a compressed (CSR) list of all ordered pairs (i, j ≠ i) closer than
//! `radius = 2h + skin`, built in parallel and in a fixed order, so that every gather loop over it
//! gives the same bits for any thread count. The skin lets one list serve all stages of a time
//! step as long as no particle moved more than `skin/2` since the list was built
//! ([`NeighborList::covers`]).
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
#[derive(Debug, Clone, PartialEq)]
pub enum GridError {
    NonFinite { index: usize },
    TooManyCells { cells: f64, particles: usize },
}

impl std::fmt::Display for GridError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GridError::NonFinite { index } => {
                write!(f, "particle {index} has a non-finite position")
            }
            GridError::TooManyCells { cells, particles } => write!(
                f,
                "the particle cloud spans {cells:.3e} cells for {particles} particles: \
                 particles have escaped far from the fluid"
            ),
        }
    }
}

impl std::error::Error for GridError {}

impl<const D: usize> CellGrid<D> {
    /// Bin `pos` into cells of edge `cell` (slightly enlarged to absorb rounding in the binning).
    pub fn new(pos: &[Vector<D>], cell: Real) -> Result<Self, GridError> {
        assert!(cell > 0.0);
        let cell = cell * (1.0 + 1e-9);
        let mut lo = Vector::<D>([Real::INFINITY; D]);
        let mut hi = Vector::<D>([Real::NEG_INFINITY; D]);
        for (i, p) in pos.iter().enumerate() {
            if !p.is_finite() {
                return Err(GridError::NonFinite { index: i });
            }
            for k in 0..D {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if pos.is_empty() {
            lo = Vector::ZERO;
            hi = Vector::ZERO;
        }
        let mut dims = [1usize; D];
        let mut total = Self::count_cells(lo, hi, cell, &mut dims);
        // A few particles flung far away (splash jets) would blow the grid up: bin over the
        // bulk of the cloud (0.1%–99.9% per axis, at least 16 particles trimmed, plus one cell)
        // and clamp the outliers into
        // the edge cells. Clamping is 1-Lipschitz in cell units, so every pair closer than a
        // cell still lands in adjacent cells: the candidates stay a superset of the neighbours.
        let cap = 16.0 * pos.len() as f64 + 4096.0;
        if total > cap {
            for k in 0..D {
                let mut xs: Vec<Real> = pos.iter().map(|p| p[k]).collect();
                let n = xs.len();
                let a = (n / 1000).max(16).min(n / 4);
                let b = n - 1 - a;
                let lo_k = *xs.select_nth_unstable_by(a, |x, y| x.total_cmp(y)).1;
                let hi_k = *xs.select_nth_unstable_by(b, |x, y| x.total_cmp(y)).1;
                lo[k] = lo_k - cell;
                hi[k] = hi_k + cell;
            }
            total = Self::count_cells(lo, hi, cell, &mut dims);
        }
        if total > cap {
            return Err(GridError::TooManyCells {
                cells: total,
                particles: pos.len(),
            });
        }
        let ncells = total as usize;
        let inv_cell = 1.0 / cell;
        let cell_of: Vec<u32> = pos
            .iter()
            .map(|p| Self::cell_index_of(*p, lo, inv_cell, &dims) as u32)
            .collect();
        let mut cell_start = vec![0u32; ncells + 1];
        for &c in &cell_of {
            cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncells {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut order = vec![0u32; pos.len()];
        for (i, &c) in cell_of.iter().enumerate() {
            order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        Ok(Self {
            origin: lo,
            inv_cell,
            dims,
            cell_start,
            order,
            cell_of,
        })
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

    /// Call `f(j)` for every particle `j` in the cells adjacent to (and including) the cell of
    /// particle `i`, in a fixed order (cells in lexicographic order, particles by index).
    #[inline]
    pub fn for_each_candidate(&self, i: usize, mut f: impl FnMut(usize)) {
        let c = self.cell_of[i] as usize;
        let mut coords = [0usize; D];
        let mut rest = c;
        for k in 0..D {
            coords[k] = rest % self.dims[k];
            rest /= self.dims[k];
        }
        let n_off = 3usize.pow(D as u32);
        for o in 0..n_off {
            let mut idx = 0usize;
            let mut ok = true;
            let mut oo = o;
            let mut stride = 1usize;
            for k in 0..D {
                let d = (oo % 3) as isize - 1;
                oo /= 3;
                let ck = coords[k] as isize + d;
                if ck < 0 || ck >= self.dims[k] as isize {
                    ok = false;
                    break;
                }
                idx += ck as usize * stride;
                stride *= self.dims[k];
            }
            if !ok {
                continue;
            }
            let (s, e) = (
                self.cell_start[idx] as usize,
                self.cell_start[idx + 1] as usize,
            );
            for &j in &self.order[s..e] {
                f(j as usize);
            }
        }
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
    indices: Vec<u32>,
    radius: Real,
    skin: Real,
    /// Positions the list was built from (for the skin check).
    ref_pos: Vec<Vector<D>>,
}

const CHUNK: usize = 256;

impl<const D: usize> NeighborList<D> {
    /// All ordered pairs (i, j ≠ i) with |r_i − r_j| < `cutoff + skin`.
    pub fn build(pos: &[Vector<D>], cutoff: Real, skin: Real) -> Result<Self, GridError> {
        let mut nl = Self::default();
        nl.rebuild(pos, cutoff, skin)?;
        Ok(nl)
    }

    /// Rebuild in place, reusing the allocations.
    pub fn rebuild(
        &mut self,
        pos: &[Vector<D>],
        cutoff: Real,
        skin: Real,
    ) -> Result<(), GridError> {
        let radius = cutoff + skin;
        let grid = CellGrid::new(pos, radius)?;
        let r2max = radius * radius;
        let n = pos.len();
        let nchunks = n.div_ceil(CHUNK);
        let parts: Vec<(Vec<u32>, Vec<u32>)> = (0..nchunks)
            .into_par_iter()
            .map(|c| {
                let (s, e) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
                let mut idx = Vec::with_capacity((e - s) * 64);
                let mut counts = Vec::with_capacity(e - s);
                for i in s..e {
                    let before = idx.len();
                    let pi = pos[i];
                    grid.for_each_candidate(i, |j| {
                        if j != i && (pos[j] - pi).norm2() < r2max {
                            idx.push(j as u32);
                        }
                    });
                    counts.push((idx.len() - before) as u32);
                }
                (idx, counts)
            })
            .collect();
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.offsets.push(0);
        self.indices.clear();
        for (idx, counts) in &parts {
            for &c in counts {
                let last = *self.offsets.last().unwrap();
                self.offsets.push(last + c as usize);
            }
            self.indices.extend_from_slice(idx);
        }
        self.radius = radius;
        self.skin = skin;
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(pos);
        Ok(())
    }

    /// Neighbours of particle `i` (candidates within `cutoff + skin` at build time).
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of stored (ordered) pairs.
    pub fn pairs(&self) -> usize {
        self.indices.len()
    }

    /// True if the list still contains every pair closer than the cutoff for positions `pos`:
    /// no particle has moved more than `skin/2` since the build.
    pub fn covers(&self, pos: &[Vector<D>]) -> bool {
        if pos.len() != self.ref_pos.len() {
            return false;
        }
        let lim = 0.25 * self.skin * self.skin;
        pos.par_iter()
            .zip(self.ref_pos.par_iter())
            .all(|(p, q)| (*p - *q).norm2() <= lim)
    }

    /// Heap bytes held by the list.
    pub fn heap_bytes(&self) -> usize {
        self.offsets.capacity() * std::mem::size_of::<usize>()
            + self.indices.capacity() * 4
            + self.ref_pos.capacity() * std::mem::size_of::<Vector<D>>()
    }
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
