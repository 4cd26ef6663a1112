//! [`NeighborList`]: the CSR list with a skin, its formats ([`ListFormat`]), the reuse test.

use super::*;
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
    /// Covered only while every particle is within half the skin of its build position (the
    /// classic Verlet test, [`Self::set_strict`]).
    strict: bool,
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

    /// The format's name, as `DELTASPH_LIST` and the reports write it.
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
pub(super) const ROW_SHIFT: u32 = 12;
pub(super) const ROW_MASK: u16 = (1 << ROW_SHIFT) - 1;

/// Rows of candidate cells per particle: 3^(D−1).
pub(super) const fn rows_of(d: usize) -> usize {
    3usize.pow(d as u32 - 1)
}

/// The source of [`NeighborList::build_id`].
static BUILDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

pub(super) const CHUNK: usize = 256;

/// The verdict of one rank's part of [`NeighborList::covers_in`].
pub(super) enum Covers {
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

    /// Keep the list only while every owned particle is within half the skin of its build
    /// position (the classic Verlet test, without the cell-motion test that keeps a list
    /// through a smooth flow): the periodic copies of a build cover no more
    /// (docs/physics.md §13).
    pub fn set_strict(&mut self, strict: bool) {
        self.strict = strict;
    }

    /// The format [`Self::force_format`] asked for.
    pub fn forced_format(&self) -> Option<ListFormat> {
        self.forced
    }

    /// The number of particles the list was built for.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True if the list was built for no particle (or not built).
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
        if self.strict {
            return Covers::Decided(false);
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
        /// The coordinates axis by axis: axis k of slot m at `k·n + m` (m).
        sorted: &'a [Real],
        /// The number of particles.
        n: usize,
        /// The slot of each particle in `sorted` (None: particle i in slot i).
        slot: Option<Vec<u32>>,
    },
}

impl<const D: usize> BuildPositions<'_, D> {
    /// The number of particles.
    pub fn len(&self) -> usize {
        match self {
            BuildPositions::Owned(v) => v.len(),
            BuildPositions::Sorted { n, .. } => *n,
        }
    }

    /// True if there is no particle.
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
