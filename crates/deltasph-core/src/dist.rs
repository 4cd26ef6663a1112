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
//!    single-process counting sort restricted to the rank, and the new keys are the ranks'
//!    offsets plus the local index (the cells of rank r all come before those of rank r + 1);
//! 3. the global sums are exact ([`crate::exact::ExactSum`]).
//!
//! Decomposition: slabs of whole cell rows along the last axis (the slowest index of the cell
//! order), cut at each re-sort so that the ranks hold equal particle counts (or given
//! fractions). Particles migrate only at re-sorts.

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

    pub fn name(self) -> &'static str {
        match self {
            HaloMode::Deep => "deep",
            HaloMode::Shallow => "shallow",
        }
    }
}

/// How the slabs are cut.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum Partition {
    /// Equal work: slabs of equal neighbour-pair counts (from the list being replaced; equal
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
    /// The cell rows of this rank's slab (at the last re-sort or adoption).
    slab: std::ops::Range<usize>,
    /// `depths[d]`: the owned particles and the halo particles within `d + 1` cell rows of the
    /// slab (`depths[0]`: the owned ones), a prefix of the local arrays ([`Scope::targets`]).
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

/// The rank owning cell row `row` for the slab starts `cuts` (`size + 1` entries).
fn owner_of(cuts: &[usize], row: usize) -> usize {
    let size = cuts.len() - 1;
    cuts[1..].partition_point(|&c| c <= row).min(size - 1)
}

/// True if cell row `row` is in the `rows` halo rows of rank `t`'s slab (or in the slab).
fn in_halo(cuts: &[usize], t: usize, row: usize, rows: usize) -> bool {
    row >= cuts[t].saturating_sub(rows) && row < cuts[t + 1] + rows
}

/// How many cell rows `row` lies outside rank `t`'s slab (0 inside it).
fn depth_of(cuts: &[usize], t: usize, row: usize) -> usize {
    if row < cuts[t] {
        cuts[t] - row
    } else {
        (row + 1).saturating_sub(cuts[t + 1])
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
        let last = D - 1;
        let row_of = |x: Vector<D>| frame.coords(x)[last];
        let mut rows = vec![0u64; frame.dims[last]];
        for x in built {
            rows[row_of(*x)] += 1;
        }
        let mut d = Domain::empty(comm, partition);
        let cuts = d.cuts(&rows);
        let mut p = Particles::default();
        let mut x = Vec::new();
        let take = |i: usize, p: &mut Particles<D>, x: &mut Vec<Vector<D>>, keys: &mut Vec<u64>| {
            p.push_from(all, i);
            x.push(built[i]);
            keys.push(i as u64);
        };
        let owners: Vec<usize> = built.iter().map(|b| owner_of(&cuts, row_of(*b))).collect();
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
                if owners[i] == s && in_halo(&cuts, me, row_of(built[i]), d.mode.rows()) {
                    take(i, &mut p, &mut x, &mut d.keys);
                }
            }
            d.links.recv[s] = p.len() - before;
        }
        let rows: Vec<usize> = x[d.owned..].iter().map(|b| row_of(*b)).collect();
        let order = d.order_halo(&cuts, &rows);
        p.permute(&order);
        x = order.iter().map(|&k| x[k as usize]).collect();
        d.keys = order.iter().map(|&k| d.keys[k as usize]).collect();
        for t in 0..size {
            if t == me {
                continue;
            }
            for (k, &key) in d.keys[..d.owned].iter().enumerate() {
                if in_halo(&cuts, t, row_of(built[key as usize]), d.mode.rows()) {
                    d.links.send[t].push(k as u32);
                }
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
            slab: 0..0,
            depths: Vec::new(),
            bytes_resort: 0,
            seconds_resort: 0.0,
            comm,
        }
    }

    pub fn comm(&self) -> &dyn Comm {
        self.comm.as_ref()
    }

    pub fn scope(&self) -> Scope<'_> {
        Scope {
            owned: self.owned,
            comm: self.comm.as_ref(),
            depths: &self.depths,
            halo: (self.mode == HaloMode::Shallow).then_some(&self.links),
        }
    }

    /// The first row of each rank's slab and the end of the last (`size + 1` cuts) for the
    /// per-row particle counts `rows`.
    fn cuts(&self, rows: &[u64]) -> Vec<usize> {
        let size = self.comm.size();
        let total: u64 = rows.iter().sum();
        let fractions: Vec<f64> = match &self.partition {
            Partition::Balanced => vec![1.0; size],
            Partition::Fractions(f) => {
                assert_eq!(f.len(), size, "one fraction per rank");
                f.clone()
            }
        };
        let sum: f64 = fractions.iter().sum();
        let mut cuts = vec![0usize; size + 1];
        let (mut row, mut acc) = (0usize, 0u64);
        let mut target = 0.0;
        for q in 1..size {
            target += fractions[q - 1] / sum;
            let goal = (target * total as f64).round() as u64;
            while row < rows.len() && acc + rows[row] <= goal {
                acc += rows[row];
                row += 1;
            }
            cuts[q] = row;
        }
        cuts[size] = rows.len();
        cuts
    }

    /// Re-sort at a list rebuild (collective): drop the halo, cut the slabs in the global
    /// frame of the owned positions, move every particle to its slab's rank, order the owned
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
        p.truncate(self.owned);
        self.keys.truncate(self.owned);
        let frame = Frame::global(&p.pos, self.scope(), cell)?;
        let last = D - 1;
        let n_rows = frame.dims[last];
        // 1. slabs balanced over the global row counts
        let row_of = |x: Vector<D>| frame.coords(x)[last];
        let mut rows = vec![0u64; n_rows];
        for (i, x) in p.pos.iter().enumerate() {
            rows[row_of(*x)] += work.map_or(1, |w| 1 + w[i]);
        }
        self.comm.sum_u64(&mut rows);
        let cuts = self.cuts(&rows);
        // 2. migration
        let mut out: Vec<Writer> = (0..size).map(|_| Writer::default()).collect();
        for i in 0..p.len() {
            put(
                &mut out[owner_of(&cuts, row_of(p.pos[i]))],
                p,
                i,
                self.keys[i],
            );
        }
        let me = self.comm.rank();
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
        // 3. the single-process order: by cell, then by key
        let cell_of: Vec<usize> = q.pos.iter().map(|x| frame.index(*x)).collect();
        let mut order: Vec<u32> = (0..q.len() as u32).collect();
        order.sort_unstable_by_key(|&i| (cell_of[i as usize], keys[i as usize]));
        q.permute(&order);
        let mut counts = vec![0u64; size];
        counts[self.comm.rank()] = q.len() as u64;
        self.comm.sum_u64(&mut counts);
        let offset: u64 = counts[..self.comm.rank()].iter().sum();
        self.owned = q.len();
        self.keys = (offset..offset + q.len() as u64).collect();
        *p = q;
        // 4. the halo: every rank's particles in the rows within HALO_ROWS of my slab
        let mut out: Vec<Writer> = (0..size).map(|_| Writer::default()).collect();
        let rows = self.mode.rows();
        for (t, w) in out.iter_mut().enumerate() {
            self.links.send[t].clear();
            if t == me {
                continue;
            }
            for i in 0..self.owned {
                if in_halo(&cuts, t, row_of(p.pos[i]), rows) {
                    self.links.send[t].push(i as u32);
                    put(w, p, i, self.keys[i]);
                }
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
        let rows: Vec<usize> = p.pos[self.owned..].iter().map(|x| row_of(*x)).collect();
        let order = self.order_halo(&cuts, &rows);
        p.permute(&order);
        self.keys = order.iter().map(|&k| self.keys[k as usize]).collect();
        Ok(frame)
    }

    /// The cell rows (along the last axis of the list's frame) of this rank's slab.
    pub fn slab(&self) -> std::ops::Range<usize> {
        self.slab.clone()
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

    /// Store the halo (the local particles after the owned ones, in refresh order, whose cell
    /// rows are `rows`) by depth, nearest rows first, and record where each refreshed particle
    /// went and the depth prefixes. Returns the local order to apply (owned first, unchanged).
    fn order_halo(&mut self, cuts: &[usize], rows: &[usize]) -> Vec<u32> {
        let me = self.comm.rank();
        self.slab = cuts[me]..cuts[me + 1];
        let depth: Vec<usize> = rows.iter().map(|&r| depth_of(cuts, me, r)).collect();
        let mut halo: Vec<u32> = (0..rows.len() as u32).collect();
        halo.sort_by_key(|&k| depth[k as usize]); // stable: refresh order within a depth
        self.links.slot = vec![0; rows.len()];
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
