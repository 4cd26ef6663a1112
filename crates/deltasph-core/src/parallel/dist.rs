//! Domain decomposition of a distributed run (docs/physics.md §12): which rank owns which
//! particles, the halo each rank holds of its neighbours' particles, and the migration of
//! particles between ranks.
//!
//! The local arrays of a rank are `[ owned | halo ]`, the halo stored by depth (nearest cell
//! rows first). The solver runs the single-process passes on them and keeps only the owned
//! results. Two ways to keep the halo ([`HaloMode`]):
//! - *shallow* (the default): [`SHALLOW_ROWS`] rows of list cells on each side of the owned
//!   slab; every pass computes the owned particles only, and before each pass the halo gets its
//!   owners' values of what the pass reads ([`Scope::sync`]);
//! - *deep*: [`HALO_ROWS`] rows, so a whole time step, all stages included, is computed without
//!   communication inside the step: the halo particles near its outer edge get wrong rates
//!   (their neighbourhood is cut), but the error travels one support per pass and never reaches
//!   the owned particles; a pass computes only the halo rows a later pass of the step still
//!   needs ([`Scope::targets`]: a prefix of the local arrays).
//!
//! Either way an exchange at the start of each step refreshes the halo's state; the reductions
//! (energies, powers, the time-step bounds, the list-reuse test) are collective.
//!
//! Bit-identity with the single-process run (for any rank count and partition) rests on three
//! rules:
//! 1. every rank bins in the same global cell frame ([`Frame::global`]) and orders the
//!    candidates of a cell by a global key (the particle's index in the single-process order),
//!    so every owned particle sees its neighbours in the single-process order;
//! 2. the re-sort at a rebuild orders the owned particles by (cell, key), which is the
//!    single-process counting sort restricted to the rank, and the new keys are the positions
//!    in the single-process order: the particles of all lower cells, over all ranks (a prefix
//!    of the global per-cell counts), plus the place in the cell;
//! 3. the global sums are exact ([`crate::exact::ExactSum`]).
//!
//! Decomposition ([`Decomposition`]): slabs of whole cell rows along the last axis (the
//! slowest index of the cell order) or stretches of a Hilbert curve through the cells, cut at
//! each re-sort into equal work (or given fractions); `auto` takes the one with the smaller
//! halo. The halo of a rank is every particle within its mode's rows of cells (Chebyshev
//! distance) of a cell holding one of its particles. Particles migrate only at re-sorts.

use crate::comm::{Comm, HaloLinks, Reader, Scope, Writer};
use crate::math::{Real, Vector};
use crate::neighbors::{Frame, GridError};
use crate::particles::Particles;
use std::sync::Arc;

/// Rows of list cells (edge 2h + skin) held as a deep halo on each side of a rank's slab: the
/// five passes of an RK4 δ-SPH step reach 5 supports = 4.3 rows, the list-reuse test two rows
/// beyond the cells of the owned particles, and particles move between re-sorts; six rows cover
/// it.
pub const HALO_ROWS: usize = 6;

/// Rows of a shallow halo: the list-reuse test's two rows beyond the owned cells and one row of
/// margin for the motion between re-sorts (the passes need one support, less than a row, and
/// get their halo values from the owners before each pass).
pub const SHALLOW_ROWS: usize = 3;

/// How a rank's halo is kept (docs/physics.md §12).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HaloMode {
    /// [`HALO_ROWS`] rows refreshed once per step; the passes compute the halo rows a later
    /// pass needs (redundant work, no communication inside a step).
    Deep,
    /// [`SHALLOW_ROWS`] rows; the passes compute the owned particles only and the halo gets
    /// its owners' values before every pass (five exchanges per RK4 step, no redundant work).
    Shallow,
}

impl HaloMode {
    /// `DELTASPH_HALO=deep|shallow` (read once), shallow by default.
    pub fn from_env() -> HaloMode {
        static M: std::sync::OnceLock<HaloMode> = std::sync::OnceLock::new();
        *M.get_or_init(|| match std::env::var("DELTASPH_HALO").ok().as_deref() {
            Some("deep") => HaloMode::Deep,
            _ => HaloMode::Shallow,
        })
    }

    /// Cell rows held on each side of the slab.
    pub fn rows(self) -> usize {
        match self {
            HaloMode::Deep => HALO_ROWS,
            HaloMode::Shallow => SHALLOW_ROWS,
        }
    }

    /// The mode's name (`deep`, `shallow`), as `DELTASPH_HALO` and the reports write it.
    pub fn name(self) -> &'static str {
        match self {
            HaloMode::Deep => "deep",
            HaloMode::Shallow => "shallow",
        }
    }
}

/// How the cells of the global grid are shared among the ranks (docs/physics.md §12).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Decomposition {
    /// At each re-sort, the one of [`Self::Slabs`] and [`Self::Curve`] whose halo holds fewer
    /// particles in all (counted exactly where the grid has at most ~4·10⁷ cell-neighbourhood
    /// visits; on larger grids the curve from 4 ranks on).
    #[default]
    Auto,
    /// Slabs of whole cell rows along the last axis (the slowest index of the cell order).
    Slabs,
    /// Ranges of the cells along a Hilbert curve through the grid: compact blocks, whose halo
    /// shrinks with the rank count in every direction (a slab's halo does not: its two faces
    /// are whole cross-sections of the domain).
    Curve,
}

impl Decomposition {
    /// `DELTASPH_DECOMPOSITION=auto|slabs|curve` (read once), auto by default.
    pub fn from_env() -> Decomposition {
        static M: std::sync::OnceLock<Decomposition> = std::sync::OnceLock::new();
        *M.get_or_init(
            || match std::env::var("DELTASPH_DECOMPOSITION").ok().as_deref() {
                Some(s) => Decomposition::parse(s).unwrap_or_default(),
                None => Decomposition::Auto,
            },
        )
    }

    /// `auto`, `slabs` or `curve`.
    pub fn parse(s: &str) -> Option<Decomposition> {
        match s {
            "auto" => Some(Decomposition::Auto),
            "slabs" => Some(Decomposition::Slabs),
            "curve" => Some(Decomposition::Curve),
            _ => None,
        }
    }

    /// The decomposition's name, as [`Self::parse`] reads it.
    pub fn name(self) -> &'static str {
        match self {
            Decomposition::Auto => "auto",
            Decomposition::Slabs => "slabs",
            Decomposition::Curve => "curve",
        }
    }
}

/// How the cells are cut: the share of the work each rank gets.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum Partition {
    /// Equal work: shares of equal neighbour-pair counts (from the list being replaced; equal
    /// particle counts at the first cut).
    #[default]
    Balanced,
    /// The fraction of the particles each rank gets (normalized; for tests of uneven cuts).
    Fractions(Vec<f64>),
}

/// One rank's part of the decomposition.
pub struct Domain<const D: usize> {
    comm: Arc<dyn Comm>,
    partition: Partition,
    /// Number of owned particles (the first ones of the local arrays).
    pub owned: usize,
    /// The global key of every local particle (owned and halo): its index in the
    /// single-process order.
    pub keys: Vec<u64>,
    /// Who sends which particle to whose halo, and where a received one goes (the halo is
    /// stored by depth).
    links: HaloLinks,
    mode: HaloMode,
    decomposition: Decomposition,
    /// The decomposition of the last re-sort (`Auto` resolved).
    used: Decomposition,
    /// The Chebyshev distance in cells of every cell of the frame of the last re-sort (or
    /// adoption) from this rank's occupied cells (capped at the halo's rows + 1).
    dist: Vec<u8>,
    /// `depths[d]`: the owned particles and the halo particles within `d + 1` cells of an
    /// occupied owned cell (`depths[0]`: the owned ones), a prefix of the local arrays
    /// ([`Scope::targets`]).
    depths: Vec<usize>,
    /// Bytes this rank sent in re-sorts (migration and halo gather; the refreshes:
    /// [`Self::refresh_stats`]).
    pub bytes_resort: u64,
    /// Seconds spent in re-sorts (communication and packing, waits for the slower ranks
    /// included).
    pub seconds_resort: f64,
}

/// A particle on the wire.
fn put<const D: usize>(w: &mut Writer, p: &Particles<D>, i: usize, key: u64) {
    for k in 0..D {
        w.f64(p.pos[i][k]);
    }
    for k in 0..D {
        w.f64(p.vel[i][k]);
    }
    w.f64(p.rho[i]);
    w.f64(p.mass[i]);
    w.u32(p.id[i]);
    w.u64(key);
}

fn get<const D: usize>(r: &mut Reader<'_>, p: &mut Particles<D>, keys: &mut Vec<u64>) {
    let mut x = Vector::<D>::ZERO;
    let mut u = Vector::<D>::ZERO;
    for k in 0..D {
        x[k] = r.f64();
    }
    for k in 0..D {
        u[k] = r.f64();
    }
    p.pos.push(x);
    p.vel.push(u);
    p.rho.push(r.f64());
    p.mass.push(r.f64());
    p.id.push(r.u32());
    keys.push(r.u64());
}

/// Bytes of the buffers for the other ranks.
fn sent(out: &[Writer], me: usize) -> u64 {
    out.iter()
        .enumerate()
        .filter(|(q, _)| *q != me)
        .map(|(_, w)| w.0.len() as u64)
        .sum()
}

/// The rank owning position `k` of a sequence cut at `cuts` (`size + 1` entries).
fn owner_of(cuts: &[usize], k: usize) -> usize {
    let size = cuts.len() - 1;
    cuts[1..].partition_point(|&c| c <= k).min(size - 1)
}

/// The cuts (`size + 1` entries: the first position of each rank and the end) of a sequence of
/// `weights` into shares of the `fractions` (normalized) of their sum: every rank's share ends
/// where the running sum comes nearest its goal (the position before on a tie).
fn split(weights: &[u64], fractions: &[f64]) -> Vec<usize> {
    let size = fractions.len();
    let total: u64 = weights.iter().sum();
    let sum: f64 = fractions.iter().sum();
    let mut cuts = vec![0usize; size + 1];
    let (mut k, mut acc) = (0usize, 0u64);
    let mut target = 0.0;
    for q in 1..size {
        target += fractions[q - 1] / sum;
        let goal = target * total as f64;
        while k < weights.len() && (acc + weights[k]) as f64 <= goal {
            acc += weights[k];
            k += 1;
        }
        // the next position too if that ends nearer the goal
        if k < weights.len() && (acc + weights[k]) as f64 - goal < goal - acc as f64 {
            acc += weights[k];
            k += 1;
        }
        cuts[q] = k;
    }
    cuts[size] = weights.len();
    cuts
}

/// The grid coordinates of cell `c` of a `dims` grid (axis 0 fastest).
fn cell_coords<const D: usize>(dims: &[usize; D], c: usize) -> [usize; D] {
    let mut x = [0usize; D];
    let mut rest = c;
    for k in 0..D {
        x[k] = rest % dims[k];
        rest /= dims[k];
    }
    x
}

/// The position of the cell at `coords` along the Hilbert curve through the cube of side
/// 2^`bits` (J. Skilling, "Programming the Hilbert curve", AIP Conf. Proc. 707, 2004: the
/// coordinates transposed into the curve's digits, then interleaved). Consecutive positions are
/// face-adjacent cells.
pub fn hilbert_index<const D: usize>(coords: [usize; D], bits: u32) -> u128 {
    let mut x = coords.map(|c| c as u64);
    if bits > 0 {
        let m = 1u64 << (bits - 1);
        // inverse undo
        let mut q = m;
        while q > 1 {
            let p = q - 1;
            for i in 0..D {
                if x[i] & q != 0 {
                    x[0] ^= p;
                } else {
                    let t = (x[0] ^ x[i]) & p;
                    x[0] ^= t;
                    x[i] ^= t;
                }
            }
            q >>= 1;
        }
        // Gray encode
        for i in 1..D {
            x[i] ^= x[i - 1];
        }
        let mut t = 0u64;
        let mut q = m;
        while q > 1 {
            if x[D - 1] & q != 0 {
                t ^= q - 1;
            }
            q >>= 1;
        }
        for v in x.iter_mut() {
            *v ^= t;
        }
    }
    let mut h = 0u128;
    for b in (0..bits).rev() {
        for v in x {
            h = (h << 1) | ((v >> b) & 1) as u128;
        }
    }
    h
}

/// Who owns which cell of the global grid (the same on every rank), and what a rank derives
/// from it: how far each cell lies from its own cells, and which ranks need its particles.
struct Cut<const D: usize> {
    dims: [usize; D],
    owner: Vec<u32>,
    /// Particles per cell (all ranks).
    count: Vec<u64>,
    /// The decomposition it was cut by (never `Auto`).
    how: Decomposition,
}

impl<const D: usize> Cut<D> {
    /// Share the cells of a `dims` grid holding `count` particles (all ranks) with `weights` of
    /// work, per cell in the cell order, into the `fractions` of the work.
    fn new(
        how: Decomposition,
        dims: [usize; D],
        count: Vec<u64>,
        weights: &[u64],
        fractions: &[f64],
        rows: usize,
    ) -> Self {
        if how == Decomposition::Auto {
            let size = fractions.len();
            let (slabs, curve) = (Decomposition::Slabs, Decomposition::Curve);
            let visits = count.len() as f64 * ((2 * rows + 1) as f64).powi(D as i32);
            if size == 1 {
                return Self::new(slabs, dims, count, weights, fractions, rows);
            }
            if visits > 4e7 {
                let pick = if size >= 4 { curve } else { slabs };
                return Self::new(pick, dims, count, weights, fractions, rows);
            }
            let a = Self::new(slabs, dims, count.clone(), weights, fractions, rows);
            let b = Self::new(curve, dims, count, weights, fractions, rows);
            return if b.halo_total(rows) < a.halo_total(rows) {
                b
            } else {
                a
            };
        }
        let cells = count.len();
        let owner = match how {
            Decomposition::Auto => unreachable!("resolved above"),
            Decomposition::Slabs => {
                // the last axis is the slowest index: a row is a run of consecutive cells
                let per_row = cells / dims[D - 1];
                let rows: Vec<u64> = weights.chunks(per_row).map(|c| c.iter().sum()).collect();
                let cuts = split(&rows, fractions);
                (0..cells)
                    .map(|c| owner_of(&cuts, c / per_row) as u32)
                    .collect()
            }
            Decomposition::Curve => {
                let side = dims.iter().copied().max().unwrap_or(1);
                let bits = usize::BITS - (side.max(2) - 1).leading_zeros();
                let mut order: Vec<(u128, u32)> = (0..cells)
                    .map(|c| (hilbert_index(cell_coords(&dims, c), bits), c as u32))
                    .collect();
                order.sort_unstable();
                let w: Vec<u64> = order.iter().map(|&(_, c)| weights[c as usize]).collect();
                let cuts = split(&w, fractions);
                let mut owner = vec![0u32; cells];
                for (k, &(_, c)) in order.iter().enumerate() {
                    owner[c as usize] = owner_of(&cuts, k) as u32;
                }
                owner
            }
        };
        Cut {
            dims,
            owner,
            count,
            how,
        }
    }

    /// The halo particles of all ranks together: every particle once per other rank that needs
    /// it.
    fn halo_total(&self, rows: usize) -> u64 {
        (0..self.owner.len())
            .filter(|&c| self.count[c] > 0)
            .map(|c| {
                let me = self.owner[c] as usize;
                self.count[c] * self.destinations(me, rows, c).len() as u64
            })
            .sum()
    }

    /// The Chebyshev distance, in cells, of every cell from the occupied cells of rank `me`
    /// (`rows + 1` for any farther): a box dilation, one cell at a time, axis by axis.
    fn distances(&self, me: usize, rows: usize) -> Vec<u8> {
        let cells = self.owner.len();
        let far = (rows + 1) as u8;
        let mut mask: Vec<bool> = (0..cells)
            .map(|c| self.owner[c] as usize == me && self.count[c] > 0)
            .collect();
        let mut dist: Vec<u8> = mask.iter().map(|&m| if m { 0 } else { far }).collect();
        let mut prev = mask.clone();
        for k in 1..=rows {
            let mut stride = 1;
            for axis in 0..D {
                let n = self.dims[axis];
                prev.copy_from_slice(&mask);
                for c in 0..cells {
                    if !prev[c] {
                        let x = (c / stride) % n;
                        mask[c] = (x > 0 && prev[c - stride]) || (x + 1 < n && prev[c + stride]);
                    }
                }
                stride *= n;
            }
            for c in 0..cells {
                if mask[c] && dist[c] == far {
                    dist[c] = k as u8;
                }
            }
        }
        dist
    }

    /// The ranks other than `me` with an occupied cell within `rows` cells of cell `c`, in
    /// increasing order.
    fn destinations(&self, me: usize, rows: usize, c: usize) -> Vec<u32> {
        let x = cell_coords(&self.dims, c);
        let lo: [usize; D] = std::array::from_fn(|k| x[k].saturating_sub(rows));
        let hi: [usize; D] = std::array::from_fn(|k| (x[k] + rows).min(self.dims[k] - 1));
        let mut out = Vec::new();
        let mut y = lo;
        loop {
            let mut idx = 0;
            for k in (0..D).rev() {
                idx = idx * self.dims[k] + y[k];
            }
            let o = self.owner[idx];
            if o as usize != me && self.count[idx] > 0 && !out.contains(&o) {
                out.push(o);
            }
            // the next cell of the box (axis 0 fastest)
            let mut k = 0;
            loop {
                if k == D {
                    out.sort_unstable();
                    return out;
                }
                if y[k] < hi[k] {
                    y[k] += 1;
                    break;
                }
                y[k] = lo[k];
                k += 1;
            }
        }
    }
}

/// The destinations of the particles of each cell (computed once per cell).
struct Destinations<'a, const D: usize> {
    cut: &'a Cut<D>,
    me: usize,
    rows: usize,
    memo: std::collections::HashMap<usize, Vec<u32>>,
}

impl<'a, const D: usize> Destinations<'a, D> {
    fn new(cut: &'a Cut<D>, me: usize, rows: usize) -> Self {
        Destinations {
            cut,
            me,
            rows,
            memo: std::collections::HashMap::new(),
        }
    }

    fn of(&mut self, c: usize) -> &[u32] {
        let (cut, me, rows) = (self.cut, self.me, self.rows);
        self.memo
            .entry(c)
            .or_insert_with(|| cut.destinations(me, rows, c))
    }
}

impl<const D: usize> Domain<D> {
    /// This rank's share of the initial particles `all` (the same set on every rank, in the
    /// single-process order): the index range r·N/P .. (r+1)·N/P, until the first re-sort
    /// moves every particle to the owner of its cell.
    pub fn new(
        comm: Arc<dyn Comm>,
        partition: Partition,
        all: Particles<D>,
    ) -> (Self, Particles<D>) {
        let (r, size) = (comm.rank(), comm.size());
        let n = all.len();
        let (a, b) = (r * n / size, (r + 1) * n / size);
        let mut p = Particles::default();
        for i in a..b {
            p.push_from(&all, i);
        }
        let mut d = Domain::empty(comm, partition);
        d.owned = b - a;
        d.keys = (a as u64..b as u64).collect();
        (d, p)
    }

    /// This rank's part of a run resumed from a checkpoint (collective): `all` is the whole
    /// state in the one-process order and `built` the positions the neighbour list was built
    /// from. The slabs are cut in the frame of `built`, a rank owns the particles whose build
    /// position is in its slab (kept in the one-process order, which between re-sorts is the
    /// order of the keys) and holds those within `HALO_ROWS` rows as halo, so that the list it
    /// builds from `built` gives its particles the one-process neighbours in the one-process
    /// order: the run continues as if it had never stopped, on any number of ranks. Returns the
    /// domain, the local particles and their build positions, and the frame of the list.
    #[allow(clippy::type_complexity)]
    pub fn adopt(
        comm: Arc<dyn Comm>,
        partition: Partition,
        all: &Particles<D>,
        built: &[Vector<D>],
        cell: Real,
    ) -> Result<(Self, Particles<D>, Vec<Vector<D>>, Frame<D>), GridError> {
        let (me, size) = (comm.rank(), comm.size());
        let frame = Frame::local(built, cell)?;
        let cells = frame.dims.iter().product::<usize>();
        let cell_of: Vec<usize> = built.iter().map(|x| frame.index(*x)).collect();
        let mut count = vec![0u64; cells];
        for &c in &cell_of {
            count[c] += 1;
        }
        let mut d = Domain::empty(comm, partition);
        let rows = d.mode.rows();
        let weights = count.clone();
        let cut = Cut::new(
            d.decomposition,
            frame.dims,
            count,
            &weights,
            &d.fractions(),
            rows,
        );
        d.used = cut.how;
        d.dist = cut.distances(me, rows);
        let mut p = Particles::default();
        let mut x = Vec::new();
        let take = |i: usize, p: &mut Particles<D>, x: &mut Vec<Vector<D>>, keys: &mut Vec<u64>| {
            p.push_from(all, i);
            x.push(built[i]);
            keys.push(i as u64);
        };
        let owners: Vec<usize> = cell_of.iter().map(|&c| cut.owner[c] as usize).collect();
        for i in 0..all.len() {
            if owners[i] == me {
                take(i, &mut p, &mut x, &mut d.keys);
            }
        }
        d.owned = p.len();
        // the halo in the order of its owners, each owner's particles in key order (as the
        // refresh sends them), and what this rank sends to whom
        for s in 0..size {
            if s == me {
                continue;
            }
            let before = p.len();
            for i in 0..all.len() {
                if owners[i] == s && d.dist[cell_of[i]] as usize <= rows {
                    take(i, &mut p, &mut x, &mut d.keys);
                }
            }
            d.links.recv[s] = p.len() - before;
        }
        let depth: Vec<usize> = x[d.owned..]
            .iter()
            .map(|b| d.dist[frame.index(*b)] as usize)
            .collect();
        let order = d.order_halo(&depth);
        p.permute(&order);
        x = order.iter().map(|&k| x[k as usize]).collect();
        d.keys = order.iter().map(|&k| d.keys[k as usize]).collect();
        let mut dest = Destinations::new(&cut, me, rows);
        for (k, &key) in d.keys[..d.owned].iter().enumerate() {
            for &t in dest.of(cell_of[key as usize]) {
                d.links.send[t as usize].push(k as u32);
            }
        }
        Ok((d, p, x, frame))
    }

    /// A domain owning nothing yet.
    fn empty(comm: Arc<dyn Comm>, partition: Partition) -> Self {
        let size = comm.size();
        Domain {
            partition,
            owned: 0,
            keys: Vec::new(),
            links: HaloLinks::new(size),
            mode: HaloMode::from_env(),
            decomposition: Decomposition::from_env(),
            used: Decomposition::Slabs,
            dist: Vec::new(),
            depths: Vec::new(),
            bytes_resort: 0,
            seconds_resort: 0.0,
            comm,
        }
    }

    /// The communicator of the run's ranks.
    pub fn comm(&self) -> &dyn Comm {
        self.comm.as_ref()
    }

    /// The scope of this rank's reductions and passes: its owned particles, the halo's depths and,
    /// with the shallow halo, its links (docs/physics.md §12).
    pub fn scope(&self) -> Scope<'_> {
        Scope {
            owned: self.owned,
            comm: self.comm.as_ref(),
            depths: &self.depths,
            halo: (self.mode == HaloMode::Shallow).then_some(&self.links),
            copies: None,
        }
    }

    /// Each rank's share of the work (not normalized).
    fn fractions(&self) -> Vec<f64> {
        let size = self.comm.size();
        match &self.partition {
            Partition::Balanced => vec![1.0; size],
            Partition::Fractions(f) => {
                assert_eq!(f.len(), size, "one fraction per rank");
                f.clone()
            }
        }
    }

    /// Re-sort at a list rebuild (collective): drop the halo, cut the cells of the global
    /// frame of the owned positions, move every particle to its cell's rank, order the owned
    /// particles by (cell, key), give them their new keys, and gather the halo. Returns the
    /// frame (the list is then built in it).
    ///
    /// `work` is each owned particle's share of the work (its neighbour count in the list being
    /// replaced; None: one each), which the balanced cut equalizes.
    pub fn resort(
        &mut self,
        p: &mut Particles<D>,
        cell: Real,
        work: Option<&[u64]>,
    ) -> Result<Frame<D>, GridError> {
        let t0 = std::time::Instant::now();
        let r = self.resort_timed(p, cell, work);
        self.seconds_resort += t0.elapsed().as_secs_f64();
        r
    }

    fn resort_timed(
        &mut self,
        p: &mut Particles<D>,
        cell: Real,
        work: Option<&[u64]>,
    ) -> Result<Frame<D>, GridError> {
        let size = self.comm.size();
        let me = self.comm.rank();
        p.truncate(self.owned);
        self.keys.truncate(self.owned);
        let frame = Frame::global(&p.pos, self.scope(), cell)?;
        let cells = frame.dims.iter().product::<usize>();
        // 1. the cells shared over the global counts and work
        let cell_of: Vec<usize> = p.pos.iter().map(|x| frame.index(*x)).collect();
        let mut tally = vec![0u64; 2 * cells];
        for (i, &c) in cell_of.iter().enumerate() {
            tally[c] += 1;
            tally[cells + c] += work.map_or(1, |w| 1 + w[i]);
        }
        self.comm.sum_u64(&mut tally);
        let weights = tally.split_off(cells);
        let cut = Cut::new(
            self.decomposition,
            frame.dims,
            tally,
            &weights,
            &self.fractions(),
            self.mode.rows(),
        );
        self.used = cut.how;
        // 2. migration
        let mut out: Vec<Writer> = (0..size).map(|_| Writer::default()).collect();
        for (i, &c) in cell_of.iter().enumerate() {
            put(&mut out[cut.owner[c] as usize], p, i, self.keys[i]);
        }
        self.bytes_resort += sent(&out, me);
        let got = self.comm.alltoall(out.into_iter().map(|w| w.0).collect());
        let mut q = Particles::default();
        let mut keys = Vec::new();
        for b in &got {
            let mut r = Reader::new(b);
            while !r.done() {
                get(&mut r, &mut q, &mut keys);
            }
        }
        // 3. the single-process order: by cell, then by key; the new keys are the positions in
        // it (the particles of the cells before, on any rank, then the place in the cell)
        let cell_of: Vec<usize> = q.pos.iter().map(|x| frame.index(*x)).collect();
        let mut order: Vec<u32> = (0..q.len() as u32).collect();
        order.sort_unstable_by_key(|&i| (cell_of[i as usize], keys[i as usize]));
        q.permute(&order);
        let mut next = vec![0u64; cells];
        let mut before = 0u64;
        for (c, n) in next.iter_mut().zip(&cut.count) {
            *c = before;
            before += n;
        }
        self.owned = q.len();
        let cells_sorted: Vec<usize> = order.iter().map(|&i| cell_of[i as usize]).collect();
        self.keys = cells_sorted
            .iter()
            .map(|&c| {
                next[c] += 1;
                next[c] - 1
            })
            .collect();
        *p = q;
        // 4. the halo: every rank's particles within the halo's rows of my occupied cells
        let rows = self.mode.rows();
        self.dist = cut.distances(me, rows);
        let mut out: Vec<Writer> = (0..size).map(|_| Writer::default()).collect();
        for t in 0..size {
            self.links.send[t].clear();
        }
        let mut dest = Destinations::new(&cut, me, rows);
        for (i, &c) in cells_sorted.iter().enumerate() {
            for &t in dest.of(c) {
                self.links.send[t as usize].push(i as u32);
                put(&mut out[t as usize], p, i, self.keys[i]);
            }
        }
        self.bytes_resort += sent(&out, me);
        let got = self.comm.alltoall(out.into_iter().map(|w| w.0).collect());
        for (s, b) in got.iter().enumerate() {
            let before = p.len();
            let mut r = Reader::new(b);
            while !r.done() {
                get(&mut r, p, &mut self.keys);
            }
            self.links.recv[s] = p.len() - before;
        }
        let depth: Vec<usize> = p.pos[self.owned..]
            .iter()
            .map(|x| self.dist[frame.index(*x)] as usize)
            .collect();
        let order = self.order_halo(&depth);
        p.permute(&order);
        self.keys = order.iter().map(|&k| self.keys[k as usize]).collect();
        Ok(frame)
    }

    /// How the cells are shared among the ranks: as asked, and as cut at the last re-sort
    /// (`Auto` resolved).
    pub fn decomposition(&self) -> (Decomposition, Decomposition) {
        (self.decomposition, self.used)
    }

    /// Share the cells by `how` from the next re-sort on (every rank must call it).
    pub fn set_decomposition(&mut self, how: Decomposition) {
        self.decomposition = how;
    }

    /// The number of halo particles.
    pub fn halo(&self) -> usize {
        self.links.recv.iter().sum()
    }

    /// How the halo is kept.
    pub fn halo_mode(&self) -> HaloMode {
        self.mode
    }

    /// Keep the halo in `mode` from the next re-sort on (which gathers a halo of its depth).
    pub fn set_halo_mode(&mut self, mode: HaloMode) {
        self.mode = mode;
    }

    /// Bytes sent and seconds spent in halo refreshes (at step starts and, with a shallow
    /// halo, before each pass).
    pub fn refresh_stats(&self) -> (u64, f64) {
        (self.links.bytes(), self.links.seconds())
    }

    /// Store the halo (the local particles after the owned ones, in refresh order, at `depth`
    /// cells from the owned ones) by depth, nearest first, and record where each refreshed
    /// particle went and the depth prefixes. Returns the local order to apply (owned first,
    /// unchanged).
    fn order_halo(&mut self, depth: &[usize]) -> Vec<u32> {
        let mut halo: Vec<u32> = (0..depth.len() as u32).collect();
        halo.sort_by_key(|&k| depth[k as usize]); // stable: refresh order within a depth
        self.links.slot = vec![0; depth.len()];
        for (new, &k) in halo.iter().enumerate() {
            self.links.slot[k as usize] = (self.owned + new) as u32;
        }
        self.depths = (0..self.mode.rows())
            .map(|d| {
                let within = if d == 0 { 0 } else { d + 1 };
                self.owned + depth.iter().filter(|&&x| x <= within).count()
            })
            .collect();
        let owned = self.owned as u32;
        (0..owned).chain(halo.iter().map(|&k| owned + k)).collect()
    }

    /// Refresh the halo's state (position, velocity, density) from its owners (collective).
    pub fn refresh_halo(&mut self, p: &mut Particles<D>) {
        let state = (&mut p.pos[..], &mut p.vel[..], &mut p.rho[..]);
        self.links
            .exchange_state(self.comm.as_ref(), self.owned, state);
    }

    /// The owned particles of every rank, in the single-process order (by key) — for output
    /// and tests (collective; every rank gets the whole set).
    pub fn gather(&self, p: &Particles<D>) -> Particles<D> {
        let mut w = Writer::default();
        for i in 0..self.owned {
            put(&mut w, p, i, self.keys[i]);
        }
        let got = self.comm.allgather(w.0);
        let mut all = Particles::default();
        let mut keys = Vec::new();
        for b in &got {
            let mut r = Reader::new(b);
            while !r.done() {
                get(&mut r, &mut all, &mut keys);
            }
        }
        let mut order: Vec<u32> = (0..all.len() as u32).collect();
        order.sort_unstable_by_key(|&i| keys[i as usize]);
        all.permute(&order);
        all
    }
}

#[cfg(test)]
mod tests {
    use super::split;

    #[test]
    fn a_split_ends_each_share_nearest_its_goal() {
        // halves of 9: the first share ends at 5 (after 1, 4) rather than 1
        assert_eq!(split(&[1, 4, 1, 1, 1, 1], &[0.5, 0.5]), vec![0, 2, 6]);
        // ... and at 4 rather than 8
        assert_eq!(split(&[1, 1, 1, 1, 4, 1], &[0.5, 0.5]), vec![0, 4, 6]);
        // a tie stays before the position
        assert_eq!(split(&[1, 2, 1], &[0.5, 0.5]), vec![0, 1, 3]);
        assert_eq!(split(&[5, 5, 5, 5], &[0.25, 0.5, 0.25]), vec![0, 1, 3, 4]);
        // every rank gets a range, empty ones included, covering the whole sequence
        assert_eq!(split(&[9, 0, 0], &[1.0, 1.0, 1.0]), vec![0, 0, 1, 3]);
    }
}
