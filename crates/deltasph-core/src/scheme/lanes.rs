//! The two passes vectorized across neighbours.
//!
//! Before a pass the state is packed into one 64-byte record per particle ([`Rec`]: position,
//! velocity, ρ − ρ0, V = m/ρ and ½⟨∇ρ⟩^L in 2D), so a neighbour's data is one cache line (the
//! RK4 integrator writes its stage states into the records directly). The neighbours of
//! particle i are then taken [`LANES`] at a time: their records are gathered into lane arrays,
//! every term is computed for all lanes without a per-lane branch (a neighbour outside the
//! support gets F = 0, a padding lane sits at r = 4h; a block with every lane outside is
//! skipped, which changes no bit) and summed into per-lane accumulators, which are reduced in a
//! fixed order at the end. The constant factors α_F, c0² and K are applied to the sums, once per
//! particle.
//!
//! Two implementations of the block: plain Rust over `[f64; LANES]` arrays (any CPU, any D,
//! both forms) and, for the 2D δ form on x86-64 with AVX2, the same operations written with
//! intrinsics (128-bit loads of record halves and an in-lane transpose). [`Level`] picks one
//! per run.
//! Rust never fuses a·b + c into an FMA on its own and the intrinsics use none, so both perform
//! the same IEEE operations in the same order: the results are bit-identical across levels and
//! thread counts (tested), and equal to the one-neighbour-at-a-time [`super::reference`] to
//! round-off (a different summation order, and V_j = m_j/ρ_j rounded once).

use super::tail::Tail;
use super::{
    DIFF_COMPUTE, DIFF_FROZEN, Physics, RENORMALIZATION_GUARD, StageOut, State, viscous_k,
};
use crate::math::{Matrix, Real, Vector};
use crate::neighbors::{NeighborList, Neighbours};
use crate::simd::Level;
use rayon::prelude::*;

/// Neighbours processed together (4 f64 = one AVX2 register).
pub const LANES: usize = 4;
/// Particles per rayon task.
const TASK: usize = 128;

type Lane = [Real; LANES];

/// Records per task of the packing loops.
const PACK_CHUNK: usize = 1024;

/// One particle's data as the passes read it. 64 bytes in 2D (one cache line).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct Rec<const D: usize> {
    pub(crate) x: [Real; D],
    pub(crate) u: [Real; D],
    /// ρ − ρ0: exact for 0.5ρ0 ≤ ρ ≤ 2ρ0 (Sterbenz), the range every accepted state is in, so
    /// ρ = (ρ − ρ0) + ρ0 and ρ_j − ρ_i = (ρ_j − ρ0) − (ρ_i − ρ0) bit for bit there.
    pub(crate) dr: Real,
    /// V = m/ρ.
    pub(crate) v: Real,
    /// ½⟨∇ρ⟩^L (δ form: read only by a pass that computes 𝒟, which writes it first). The
    /// standard form's AVX2 stage pass keeps m and c0²(ρ − ρ0)/ρ² in slots 0 and 1 instead
    /// ([`Workspace::set_standard_terms`]).
    pub(crate) gh: [Real; D],
}

impl<const D: usize> Rec<D> {
    /// The state of one particle: position, velocity, density (stored as ρ − ρ0) and V = m/ρ
    /// (what [`Workspace::pack`] writes).
    #[inline(always)]
    pub(crate) fn set(&mut self, x: Vector<D>, u: Vector<D>, rho: Real, mass: Real, rho0: Real) {
        self.x = x.0;
        self.u = u.0;
        self.dr = rho - rho0;
        self.v = mass / rho;
    }

    /// The velocity.
    #[inline(always)]
    pub(crate) fn velocity(&self) -> Vector<D> {
        Vector(self.u)
    }

    /// ρ (exact in the range of [`Rec::dr`]).
    #[inline(always)]
    pub(crate) fn rho(&self, rho0: Real) -> Real {
        self.dr + rho0
    }
}

impl<const D: usize> Default for Rec<D> {
    fn default() -> Self {
        Rec {
            x: [0.0; D],
            u: [0.0; D],
            dr: 0.0,
            v: 0.0,
            gh: [0.0; D],
        }
    }
}

/// Scratch memory of the passes (the packed records), reused from call to call.
#[derive(Clone, Debug)]
pub struct Workspace<const D: usize> {
    pack: Vec<Rec<D>>,
    level: Level,
    /// The wall images of the packed state (empty without walls).
    pub(crate) tail: Tail<D>,
    /// True while `tail` was built from the current records (positions, velocities,
    /// densities; the gradients are rewritten separately).
    pub(crate) tail_fresh: bool,
}

impl<const D: usize> Default for Workspace<D> {
    fn default() -> Self {
        Self::with_level(Level::detect())
    }
}

impl<const D: usize> Workspace<D> {
    /// A workspace whose passes run at `level` (the baseline if this CPU lacks it).
    pub fn with_level(level: Level) -> Self {
        let level = if Level::available().contains(&level) {
            level
        } else {
            Level::Baseline
        };
        Self {
            pack: Vec::new(),
            level,
            tail: Tail::default(),
            tail_fresh: false,
        }
    }

    pub fn level(&self) -> Level {
        self.level
    }

    pub fn heap_bytes(&self) -> usize {
        self.pack.capacity() * std::mem::size_of::<Rec<D>>() + self.tail.heap_bytes()
    }

    /// The records and the tail, borrowed apart.
    pub(crate) fn parts(&mut self) -> WorkspaceParts<'_, D> {
        WorkspaceParts {
            pack: &self.pack,
            tail: &mut self.tail,
        }
    }

    /// The tail (wall images) of the last pass.
    pub fn tail(&self) -> &Tail<D> {
        &self.tail
    }

    /// Pack `st` into the records (⟨∇ρ⟩^L zeroed).
    pub(super) fn pack(&mut self, st: &State<'_, D>, rho0: Real) {
        let n = st.pos.len();
        self.tail_fresh = false;
        self.pack.resize(n, Rec::default());
        self.pack
            .par_chunks_mut(PACK_CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| {
                for (m, r) in chunk.iter_mut().enumerate() {
                    let i = c * PACK_CHUNK + m;
                    r.set(st.pos[i], st.vel[i], st.rho[i], st.mass[i], rho0);
                    r.gh = [0.0; D];
                }
            });
    }

    /// Write ½⟨∇ρ⟩^L into the packed records (exact: a power-of-two scaling).
    pub(super) fn set_gradient(&mut self, grad: &[Vector<D>]) {
        assert_eq!(grad.len(), self.pack.len(), "gradient array length");
        self.pack
            .par_chunks_mut(PACK_CHUNK)
            .zip(grad.par_chunks(PACK_CHUNK))
            .for_each(|(recs, g)| {
                for (r, g) in recs.iter_mut().zip(g) {
                    r.gh = (*g * 0.5).0;
                }
            });
    }

    /// Write what the standard form's AVX2 passes read of each neighbour into the records'
    /// gradient slots (unused by that form): `gh[0]` = m_j and `gh[1]` = c0² (ρ_j − ρ0)/ρ_j²,
    /// the very operations the lane arrays do per pair (so the same bits), once per particle.
    pub(super) fn set_standard_terms(&mut self, mass: &[Real], c: &Consts) {
        assert_eq!(mass.len(), self.pack.len(), "mass array length");
        assert!(D >= 2, "the standard terms take two gradient slots");
        self.pack
            .par_chunks_mut(PACK_CHUNK)
            .zip(mass.par_chunks(PACK_CHUNK))
            .for_each(|(recs, m)| {
                for (r, &m) in recs.iter_mut().zip(m) {
                    r.gh = [0.0; D];
                    r.gh[0] = m;
                    r.gh[1] = standard_pi_rho2(c, r.dr);
                }
            });
    }

    /// The packed records, resized to `n`: an integrator writes its stage state here directly
    /// ([`Rec::set`]) and then runs [`crate::scheme::Physics::stage_packed`] on them.
    pub(crate) fn records_mut(&mut self, n: usize) -> &mut [Rec<D>] {
        self.tail_fresh = false;
        self.pack.resize(n, Rec::default());
        &mut self.pack
    }

    /// The packed records.
    pub(crate) fn records(&self) -> &[Rec<D>] {
        &self.pack
    }
}

/// [`Workspace::parts`].
pub(crate) struct WorkspaceParts<'a, const D: usize> {
    pub pack: &'a [Rec<D>],
    pub tail: &'a mut Tail<D>,
}

/// One particle's work in a pass.
pub(super) trait Kernel: Sync {
    type Out: Send;
    /// The output for particle `i` and its number of neighbours inside the support.
    fn run(&self, i: usize) -> (Self::Out, u32);
}

#[inline(always)]
fn run_task<K: Kernel>(k: &K, start: usize, out: &mut [K::Out]) -> u64 {
    let mut pairs = 0u64;
    for (m, o) in out.iter_mut().enumerate() {
        let (v, n) = k.run(start + m);
        *o = v;
        pairs += n as u64;
    }
    pairs
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_task_avx2<K: Kernel>(k: &K, start: usize, out: &mut [K::Out]) -> u64 {
    run_task(k, start, out)
}

/// Run `k` for every particle (in parallel tasks of [`TASK`] particles), returning the pairs.
pub(super) fn run_pass<K: Kernel>(level: Level, k: &K, out: &mut [K::Out]) -> u64 {
    out.par_chunks_mut(TASK)
        .enumerate()
        .map(|(c, chunk)| {
            let start = c * TASK;
            match level {
                // SAFETY: a `Workspace` holds `Avx2` only if this CPU has AVX2.
                #[cfg(target_arch = "x86_64")]
                Level::Avx2 => unsafe { run_task_avx2(k, start, chunk) },
                _ => run_task(k, start, chunk),
            }
        })
        .sum()
}

/// The constants of a pass, copied out of [`Physics`] once so that the lane loops see plain
/// locals (the same operations in the same order as [`crate::kernel::Wendland::f`] and
/// [`Physics::pressure`]).
#[derive(Clone, Copy)]
pub(super) struct Consts {
    /// (2h)².
    s2: Real,
    /// 1/(2h): F = α_F (1 − r/(2h))³ (kernel.rs), α_F applied to the sums, not to each pair.
    half_inv_h: Real,
    /// The normalisation α_F of F.
    alpha_f: Real,
    c02: Real,
    rho0: Real,
    k_visc: Real,
    /// η² = 0.01h².
    eta2: Real,
    /// Distance of the padding lanes (4h).
    far: Real,
}

impl Consts {
    pub(super) fn new<const D: usize>(phys: &Physics<D>) -> Self {
        let h = phys.kernel.h();
        Consts {
            s2: phys.kernel.support().powi(2),
            half_inv_h: 0.5 / h,
            alpha_f: phys.kernel.f_inside(0.0),
            c02: phys.c0 * phys.c0,
            rho0: phys.rho0,
            k_visc: viscous_k(D),
            eta2: 0.01 * h * h,
            far: 2.0 * phys.kernel.support(),
        }
    }
}

/// Neighbour data of one block of lanes, r_ji = r_j − r_i and u_ji = u_j − u_i.
struct Block<const D: usize> {
    r: [Lane; D],
    u: [Lane; D],
    /// ρ_j − ρ0.
    dr: Lane,
    v: Lane,
    /// ½⟨∇ρ⟩^L_j.
    gh: [Lane; D],
}

/// Gather the records `idx` relative to particle i. With `PAD`, lanes `n..` are padding: a copy
/// of particle i moved to r_ji = (4h, 0, …), outside the support.
#[inline(always)]
fn gather<const D: usize, const PAD: bool>(
    me: &Rec<D>,
    pack: &[Rec<D>],
    idx: &[u32; LANES],
    n: usize,
    far: Real,
) -> Block<D> {
    let mut b = Block {
        r: [[0.0; LANES]; D],
        u: [[0.0; LANES]; D],
        dr: [0.0; LANES],
        v: [0.0; LANES],
        gh: [[0.0; LANES]; D],
    };
    for l in 0..LANES {
        let rec = &pack[idx[l] as usize];
        for k in 0..D {
            b.r[k][l] = rec.x[k] - me.x[k];
            b.u[k][l] = rec.u[k] - me.u[k];
            b.gh[k][l] = rec.gh[k];
        }
        b.dr[l] = rec.dr;
        b.v[l] = rec.v;
    }
    if PAD {
        for l in n..LANES {
            b.r[0][l] = far;
            for k in 1..D {
                b.r[k][l] = 0.0;
            }
        }
    }
    b
}

/// `nb` with the entries of a [`Neighbours::Gaps`] list decoded into `buf` (as
/// [`Neighbours::Wide`]), other formats as they are: what the passes visit in blocks. Decoding
/// first, outside the vectorized blocks, keeps the code's branches out of the pass's work.
#[inline(always)]
pub(crate) fn decoded<'a>(nb: Neighbours<'a>, buf: &'a mut GapBuffer) -> Neighbours<'a> {
    match nb {
        Neighbours::Gaps { stream, len } => Neighbours::Wide(buf.decode(stream, len)),
        nb => nb,
    }
}

/// Room for the decoded indices of a [`Neighbours::Gaps`] list: on the stack up to
/// [`GapBuffer::STACK`] neighbours (left uninitialized until decoded), else on the heap.
pub(crate) struct GapBuffer {
    stack: std::mem::MaybeUninit<[u32; GapBuffer::STACK]>,
    heap: Vec<u32>,
}

impl GapBuffer {
    const STACK: usize = 1024;

    #[inline(always)]
    pub(crate) fn new() -> Self {
        GapBuffer {
            stack: std::mem::MaybeUninit::uninit(),
            heap: Vec::new(),
        }
    }

    /// The `len` indices of `stream`.
    #[inline(always)]
    pub(crate) fn decode(
        &mut self,
        mut stream: crate::neighbors::GapStream<'_>,
        len: usize,
    ) -> &[u32] {
        if len > Self::STACK {
            self.heap.clear();
            self.heap.extend((0..len).map(|_| stream.next_index()));
            return &self.heap;
        }
        let base = self.stack.as_mut_ptr() as *mut u32;
        let mut k = 0;
        while k + LANES <= len {
            let b = stream.next4();
            // SAFETY: k + 4 <= len <= STACK
            unsafe { std::ptr::copy_nonoverlapping(b.as_ptr(), base.add(k), LANES) };
            k += LANES;
        }
        while k < len {
            // SAFETY: k < len <= STACK
            unsafe { base.add(k).write(stream.next_index()) };
            k += 1;
        }
        // SAFETY: the first len entries were written above
        unsafe { std::slice::from_raw_parts(base, len) }
    }
}

/// Visit the neighbour list of particle `i` in blocks of [`LANES`]: the body runs for every
/// full block, then for the rest padded with index `i` (a macro rather than a function taking
/// closures, so that everything inlines into the `target_feature` task).
macro_rules! for_each_block {
    ($list:expr, $i:expr, |$idx:ident, $n:ident, $pad:ident| $body:block) => {{
        // absolute indices of the neighbours k..k + LANES (decoded from the list's entries)
        match $list {
            Neighbours::Wide(list) => {
                for_each_block!(@decoded list, $i, |e: u32| e, |$idx, $n, $pad| $body)
            }
            // decoded by the passes before they reach the blocks ([`decoded`])
            Neighbours::Gaps { .. } => unreachable!("a gap list reached the blocks undecoded"),
            Neighbours::Rows { bases, list } => for_each_block!(
                @decoded list, $i, |e: u16| crate::neighbors::row_index(bases, e),
                |$idx, $n, $pad| $body
            ),
            Neighbours::Narrow { base, list } => {
                for_each_block!(@decoded list, $i, |e: u16| base + e as u32, |$idx, $n, $pad| $body)
            }
        }
    }};
    // the entries of a list, `$decode` giving the index of each
    (@decoded $list:expr, $i:expr, $decode:expr, |$idx:ident, $n:ident, $pad:ident| $body:block) => {{
        let decode = $decode;
        let mut chunks = $list.chunks_exact(LANES);
        for c in &mut chunks {
            let abs: [u32; LANES] = std::array::from_fn(|l| decode(c[l]));
            let $idx = &abs;
            let $n = LANES;
            let $pad = false;
            $body
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut tail = [$i as u32; LANES];
            for (t, &r) in tail.iter_mut().zip(rest) {
                *t = decode(r);
            }
            let $idx = &tail;
            let $n = rest.len();
            let $pad = true;
            $body
        }
    }};
}

/// Sum of the lanes in a fixed order: (a0 + a2) + (a1 + a3).
#[inline(always)]
fn hsum(a: Lane) -> Real {
    (a[0] + a[2]) + (a[1] + a[3])
}

#[inline(always)]
fn hmax(a: Lane) -> Real {
    let mut m: Real = 0.0;
    for x in a {
        m = if x > m { x } else { m };
    }
    m
}

/// r², the masked kernel F/α_F = (1 − r/(2h))³ for every lane (0 outside the support) and the
/// inside mask as 0/1; None if every lane is outside the support (such a block adds only ±0 to
/// sums that start at +0, so skipping it changes no bit: see `avx2::support`).
#[inline(always)]
fn kernel_f<const D: usize>(c: &Consts, b: &Block<D>) -> Option<(Lane, Lane, Lane)> {
    let mut r2 = [0.0; LANES];
    for l in 0..LANES {
        r2[l] = b.r[0][l] * b.r[0][l];
        for k in 1..D {
            r2[l] += b.r[k][l] * b.r[k][l];
        }
    }
    if !r2.iter().any(|&x| x < c.s2) {
        return None;
    }
    let mut f = [0.0; LANES];
    let mut inside = [0.0; LANES];
    for l in 0..LANES {
        // F = α_F (1 − r/(2h))³ (kernel.rs)
        let t = 1.0 - r2[l].sqrt() * c.half_inv_h;
        let fl = t * t * t;
        let ok = r2[l] < c.s2;
        f[l] = if ok { fl } else { 0.0 };
        inside[l] = if ok { 1.0 } else { 0.0 };
    }
    Some((r2, f, inside))
}

/// Dot product of two lane vectors, in the order the intrinsics use.
#[inline(always)]
fn dot_lanes<const D: usize>(a: &[Lane; D], b: &[Lane; D]) -> Lane {
    let mut s = [0.0; LANES];
    for l in 0..LANES {
        s[l] = a[0][l] * b[0][l];
        for k in 1..D {
            s[l] += a[k][l] * b[k][l];
        }
    }
    s
}

/// Per-lane sums of the gradient pass.
struct GradAcc<const D: usize> {
    linv: [[Lane; D]; D],
    raw: [Lane; D],
    cnt: Lane,
}

/// Pass A: L_i and ⟨∇ρ⟩^L_i (eq 5); see [`Physics::renormalized_gradient`].
pub(super) struct GradientKernel<'a, const D: usize> {
    pub c: Consts,
    pub nb: &'a NeighborList<D>,
    pub pack: &'a [Rec<D>],
    /// The filled tail (wall images), if any.
    pub tail: Option<&'a Tail<D>>,
    pub level: Level,
}

impl<const D: usize> GradientKernel<'_, D> {
    #[inline(always)]
    fn block<const PAD: bool>(
        &self,
        me: &Rec<D>,
        cand: &[Rec<D>],
        idx: &[u32; LANES],
        n: usize,
        a: &mut GradAcc<D>,
    ) {
        let b = gather::<D, PAD>(me, cand, idx, n, self.c.far);
        let Some((_, f, inside)) = kernel_f(&self.c, &b) else {
            return;
        };
        let dri = me.dr;
        // rf = r_ji F V_j / α_F: L⁻¹ += r_ji ⊗ rf, raw += (ρ_j − ρ_i) rf
        let mut rf = [[0.0; LANES]; D];
        let mut dj = [0.0; LANES];
        for l in 0..LANES {
            let fv = f[l] * b.v[l];
            for p in 0..D {
                rf[p][l] = b.r[p][l] * fv;
            }
            dj[l] = b.dr[l] - dri;
        }
        for p in 0..D {
            for q in p..D {
                for l in 0..LANES {
                    a.linv[p][q][l] += b.r[q][l] * rf[p][l];
                }
            }
            for l in 0..LANES {
                a.raw[p][l] += rf[p][l] * dj[l];
            }
        }
        for l in 0..LANES {
            a.cnt[l] += inside[l];
        }
    }

    #[inline(always)]
    fn accumulate(&self, i: usize) -> GradAcc<D> {
        let mut buf = GapBuffer::new();
        let nb = decoded(self.nb.of(i), &mut buf);
        #[cfg(target_arch = "x86_64")]
        if D == 2 && self.level == Level::Avx2 {
            // SAFETY: D == 2, so the records are `Rec<2>` and the accumulators `GradAcc<2>`
            // (the same types); the level is Avx2 only on CPUs with AVX2.
            unsafe {
                let pack = &*(self.pack as *const [Rec<D>] as *const [Rec<2>]);
                let a = avx2::gradient(&self.c, nb, pack, i);
                return std::mem::transmute_copy::<GradAcc<2>, GradAcc<D>>(&a);
            }
        }
        #[cfg(target_arch = "x86_64")]
        if D == 3 && self.level == Level::Avx2 {
            // SAFETY: D == 3, so the records are `Rec<3>` and the accumulators `GradAcc<3>`;
            // the level is Avx2 only on CPUs with AVX2.
            unsafe {
                let pack = &*(self.pack as *const [Rec<D>] as *const [Rec<3>]);
                let a = avx2_3d::gradient(&self.c, nb, pack, i);
                return std::mem::transmute_copy::<GradAcc<3>, GradAcc<D>>(&a);
            }
        }
        let mut a = GradAcc::zero();
        let me = &self.pack[i];
        for_each_block!(nb, i, |idx, n, pad| {
            if pad {
                self.block::<true>(me, self.pack, idx, n, &mut a)
            } else {
                self.block::<false>(me, self.pack, idx, n, &mut a)
            }
        });
        a
    }

    /// The sums over particle i's neighbours in the tail (None if it has none).
    #[inline(always)]
    fn accumulate_tail(&self, i: usize) -> Option<GradAcc<D>> {
        let t = self.tail?;
        let list = t.of(i);
        let pad = *list.first()? as usize;
        let mut a = GradAcc::zero();
        let me = &self.pack[i];
        for_each_block!(Neighbours::Wide(list), pad, |idx, n, padded| {
            if padded {
                self.block::<true>(me, &t.recs, idx, n, &mut a)
            } else {
                self.block::<false>(me, &t.recs, idx, n, &mut a)
            }
        });
        Some(a)
    }
}

impl<const D: usize> GradAcc<D> {
    fn zero() -> Self {
        GradAcc {
            linv: [[[0.0; LANES]; D]; D],
            raw: [[0.0; LANES]; D],
            cnt: [0.0; LANES],
        }
    }
}

impl<const D: usize> Kernel for GradientKernel<'_, D> {
    type Out = Vector<D>;

    #[inline(always)]
    fn run(&self, i: usize) -> (Vector<D>, u32) {
        let a = self.accumulate(i);
        let w = self.accumulate_tail(i);
        let mut linv = Matrix::<D>::ZERO;
        let mut raw = Vector::<D>::ZERO;
        let alpha = self.c.alpha_f;
        // the tail's sums join the fluid's (images are neighbours like any other)
        let both = |f: Lane, t: Option<Lane>| match t {
            Some(t) => hsum(f) + hsum(t),
            None => hsum(f),
        };
        for p in 0..D {
            for q in p..D {
                linv.0[p][q] = both(a.linv[p][q], w.as_ref().map(|w| w.linv[p][q])) * alpha;
                linv.0[q][p] = linv.0[p][q];
            }
            raw[p] = both(a.raw[p], w.as_ref().map(|w| w.raw[p])) * alpha;
        }
        let cnt = both(a.cnt, w.as_ref().map(|w| w.cnt));
        let g = if linv.min_eigenvalue_sym() < RENORMALIZATION_GUARD {
            raw
        } else {
            match linv.inverse() {
                Some(l) => l.mul_vec(raw),
                None => raw,
            }
        };
        (g, cnt as u32)
    }
}

/// p_i/ρ_i² of the standard form (eq 1, p = c0²(ρ − ρ0)) from ρ_i − ρ0: c0²(ρ_i − ρ0)/ρ_i², for
/// the lane arrays' i and j terms, the intrinsics and [`Workspace::set_standard_terms`], so all
/// share their bits.
#[inline(always)]
fn standard_pi_rho2(c: &Consts, dr: Real) -> Real {
    let rho = dr + c.rho0;
    c.c02 * dr / (rho * rho)
}

/// Pass B: rates and powers of one stage; see [`Physics::stage`].
pub(super) struct StageKernel<
    'a,
    const D: usize,
    const DELTA_FORM: bool,
    const DIFF: u8,
    const VISC: bool,
> {
    pub phys: &'a Physics<D>,
    pub c: Consts,
    pub nb: &'a NeighborList<D>,
    pub pack: &'a [Rec<D>],
    /// Masses (the standard form's m_j).
    pub mass: &'a [Real],
    pub frozen: &'a [Real],
    /// The filled tail (wall images), if any: its sums are kept apart (the wall part of the
    /// rates, [`StageOut::drho_wall`], [`StageOut::acc_wall`]).
    pub tail: Option<&'a Tail<D>>,
    pub level: Level,
}

/// Per-lane sums of the stage pass.
#[derive(Clone, Copy)]
struct StageAcc<const D: usize> {
    div: Lane,
    ap: [Lane; D],
    av: [Lane; D],
    dsum: Lane,
    max_pi: Lane,
    cnt: Lane,
}

impl<const D: usize, const DELTA_FORM: bool, const DIFF: u8, const VISC: bool>
    StageKernel<'_, D, DELTA_FORM, DIFF, VISC>
{
    /// One block of candidates `idx` of `cand` (the fluid records and masses, or the tail's).
    /// With `VISC_U` the viscous term uses the candidates' own viscous velocities `uv`
    /// (no-slip images) instead of their velocities.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block<const PAD: bool, const VISC_U: bool>(
        &self,
        me: &Rec<D>,
        cand: &[Rec<D>],
        cmass: &[Real],
        uv: &[[Real; D]],
        idx: &[u32; LANES],
        n: usize,
        a: &mut StageAcc<D>,
    ) {
        let c = self.c;
        let b = gather::<D, PAD>(me, cand, idx, n, c.far);
        let Some((r2, f, inside)) = kernel_f(&c, &b) else {
            return;
        };
        let dri = me.dr;
        // the sums are taken without the constant factors α_F (of F), c0² (of the pressure in
        // the δ form) and K (of π_ij), which `run` applies once per particle
        let mut fv = [0.0; LANES];
        for l in 0..LANES {
            fv[l] = f[l] * b.v[l]; // F_ij V_j
        }
        let ur = dot_lanes(&b.u, &b.r);
        let mut coef = [0.0; LANES];
        if DELTA_FORM {
            for l in 0..LANES {
                a.div[l] += ur[l] * fv[l]; // eq 3, continuity: u_ji·∇_iW_ij V_j
                coef[l] = (b.dr[l] + dri) * fv[l]; // (p_j + p_i) F_ij V_j / c0²
            }
        } else {
            let pi_rho2 = standard_pi_rho2(&c, dri);
            for l in 0..LANES {
                let mf = cmass[idx[l] as usize] * f[l];
                a.div[l] += ur[l] * mf; // eq 1, continuity: m_j u_ji·∇_iW_ij
                coef[l] = (standard_pi_rho2(&c, b.dr[l]) + pi_rho2) * mf;
            }
        }
        for k in 0..D {
            for l in 0..LANES {
                a.ap[k][l] += b.r[k][l] * coef[l]; // eq 1 / eq 3, momentum (∇_iW_ij = F_ij r_ji)
            }
        }
        if VISC {
            // π_ij = K u_ji·r_ji/|r_ji|² (eq 2); the time-step bound uses π_ij regularized with
            // η² = 0.01h² (see reference.rs)
            let urv = if VISC_U {
                // (u^ν_j − u_i)·r_ji with the images' viscous velocities
                let mut du = [[0.0; LANES]; D];
                for l in 0..LANES {
                    for k in 0..D {
                        du[k][l] = uv[idx[l] as usize][k] - me.u[k];
                    }
                }
                dot_lanes(&du, &b.r)
            } else {
                ur
            };
            let mut cv = [0.0; LANES];
            for l in 0..LANES {
                cv[l] = urv[l] / r2[l] * fv[l];
                let m = c.k_visc * urv[l].abs() / (r2[l] + c.eta2) * inside[l];
                a.max_pi[l] = if m > a.max_pi[l] { m } else { a.max_pi[l] };
            }
            for k in 0..D {
                for l in 0..LANES {
                    a.av[k][l] += b.r[k][l] * cv[l];
                }
            }
        }
        if DIFF == DIFF_COMPUTE {
            // ψ_ji = (ρ_j − ρ_i) − ½(⟨∇ρ⟩^L_i + ⟨∇ρ⟩^L_j)·r_ji (eq 5), with the halves stored
            let mut gs = [[0.0; LANES]; D];
            for k in 0..D {
                for l in 0..LANES {
                    gs[k][l] = me.gh[k] + b.gh[k][l];
                }
            }
            let gr = dot_lanes(&gs, &b.r);
            for l in 0..LANES {
                let psi = (b.dr[l] - dri) - gr[l];
                a.dsum[l] += psi * fv[l];
            }
        }
        for l in 0..LANES {
            a.cnt[l] += inside[l];
        }
    }

    #[inline(always)]
    fn accumulate(&self, i: usize) -> StageAcc<D> {
        let mut buf = GapBuffer::new();
        let nb = decoded(self.nb.of(i), &mut buf);
        #[cfg(target_arch = "x86_64")]
        if D == 2 && self.level == Level::Avx2 {
            // SAFETY: D == 2, so the records are `Rec<2>` and the accumulators `StageAcc<2>`
            // (the same types); the level is Avx2 only on CPUs with AVX2; the standard form's
            // records hold m_j and c0²(ρ_j − ρ0)/ρ_j² (`Workspace::set_standard_terms`).
            unsafe {
                let pack = &*(self.pack as *const [Rec<D>] as *const [Rec<2>]);
                let a = avx2::stage::<DIFF, VISC, DELTA_FORM>(&self.c, nb, pack, i);
                return std::mem::transmute_copy::<StageAcc<2>, StageAcc<D>>(&a);
            }
        }
        #[cfg(target_arch = "x86_64")]
        if D == 3 && self.level == Level::Avx2 {
            // SAFETY: D == 3, so the records are `Rec<3>` and the accumulators `StageAcc<3>`;
            // the level is Avx2 only on CPUs with AVX2 (the standard form: as in 2D).
            unsafe {
                let pack = &*(self.pack as *const [Rec<D>] as *const [Rec<3>]);
                let a = avx2_3d::stage::<DIFF, VISC, DELTA_FORM>(&self.c, nb, pack, i);
                return std::mem::transmute_copy::<StageAcc<3>, StageAcc<D>>(&a);
            }
        }
        let mut a = StageAcc::<D>::zero();
        let me = &self.pack[i];
        let (p, m) = (self.pack, self.mass);
        for_each_block!(nb, i, |idx, n, pad| {
            if pad {
                self.block::<true, false>(me, p, m, &[], idx, n, &mut a)
            } else {
                self.block::<false, false>(me, p, m, &[], idx, n, &mut a)
            }
        });
        a
    }

    /// The sums over particle i's neighbours in the tail (None if it has none); always the
    /// lane arrays (the tail is a thin layer: no intrinsics needed).
    #[inline(always)]
    fn accumulate_tail(&self, i: usize) -> Option<StageAcc<D>> {
        let t = self.tail?;
        let list = t.of(i);
        let pad = *list.first()? as usize;
        let mut a = StageAcc::<D>::zero();
        let me = &self.pack[i];
        let (p, m, uv) = (&t.recs[..], &t.mass[..], &t.u_visc[..]);
        let visc_u = VISC && !uv.is_empty();
        for_each_block!(Neighbours::Wide(list), pad, |idx, n, padded| {
            match (padded, visc_u) {
                (true, false) => self.block::<true, false>(me, p, m, uv, idx, n, &mut a),
                (false, false) => self.block::<false, false>(me, p, m, uv, idx, n, &mut a),
                (true, true) => self.block::<true, true>(me, p, m, uv, idx, n, &mut a),
                (false, true) => self.block::<false, true>(me, p, m, uv, idx, n, &mut a),
            }
        });
        Some(a)
    }
}

impl<const D: usize> StageAcc<D> {
    fn zero() -> Self {
        StageAcc {
            div: [0.0; LANES],
            ap: [[0.0; LANES]; D],
            av: [[0.0; LANES]; D],
            dsum: [0.0; LANES],
            max_pi: [0.0; LANES],
            cnt: [0.0; LANES],
        }
    }
}

impl<const D: usize, const DELTA_FORM: bool, const DIFF: u8, const VISC: bool> Kernel
    for StageKernel<'_, D, DELTA_FORM, DIFF, VISC>
{
    type Out = StageOut<D>;

    #[inline(always)]
    fn run(&self, i: usize) -> (StageOut<D>, u32) {
        let phys = self.phys;
        let c = &self.c;
        let a = self.accumulate(i);
        let me = &self.pack[i];
        let (ri, rhoi) = (Vector(me.x), me.rho(c.rho0));
        // the constant factors the block sums leave out (see `block`)
        let alpha = c.alpha_f;
        let div = hsum(a.div) * alpha;
        let ap_scale = if DELTA_FORM { alpha * c.c02 } else { alpha };
        let mut ap = Vector::<D>::ZERO;
        let mut av = Vector::<D>::ZERO;
        for k in 0..D {
            ap[k] = hsum(a.ap[k]) * ap_scale;
            av[k] = hsum(a.av[k]) * (alpha * c.k_visc);
        }
        let w = self.accumulate_tail(i);
        // 𝒟_i = 2 Σ_j ψ_ji F_ij V_j (eq 4), images included
        let d_i = match DIFF {
            DIFF_COMPUTE => match &w {
                Some(w) => (hsum(a.dsum) + hsum(w.dsum)) * (2.0 * alpha),
                None => hsum(a.dsum) * (2.0 * alpha),
            },
            DIFF_FROZEN => self.frozen[i],
            _ => 0.0,
        };
        let dhc = phys.delta * phys.kernel.h() * phys.c0;
        let acc_visc = if VISC {
            av * (phys.mu / rhoi) // (μ/ρ_i) Σ π_ij ∇_iW_ij V_j (eq 1 and 3)
        } else {
            Vector::ZERO
        };
        let (drho, acc_p) = if DELTA_FORM {
            (-rhoi * div + dhc * d_i, ap * (-1.0 / rhoi))
        } else {
            (-div, -ap)
        };
        let mut max_pi = hmax(a.max_pi);
        let mut pairs = hsum(a.cnt) as u32;
        let mut out = StageOut {
            drho,
            acc: acc_p + acc_visc + phys.body.force(ri),
            acc_visc,
            diffusion: d_i,
            max_pi,
            ..Default::default()
        };
        if let Some(w) = w {
            // the wall part: the same terms over the images (eq 9 and 13 take them apart)
            let div_w = hsum(w.div) * alpha;
            let mut ap_w = Vector::<D>::ZERO;
            let mut av_w = Vector::<D>::ZERO;
            for k in 0..D {
                ap_w[k] = hsum(w.ap[k]) * ap_scale;
                av_w[k] = hsum(w.av[k]) * (alpha * c.k_visc);
            }
            let (drho_w, acc_pw) = if DELTA_FORM {
                (-rhoi * div_w, ap_w * (-1.0 / rhoi))
            } else {
                (-div_w, -ap_w)
            };
            let acc_w = if VISC {
                acc_pw + av_w * (phys.mu / rhoi)
            } else {
                acc_pw
            };
            max_pi = max_pi.max(hmax(w.max_pi));
            pairs += hsum(w.cnt) as u32;
            out.drho = drho + drho_w;
            out.acc = acc_p + acc_visc + acc_w + phys.body.force(ri);
            out.drho_wall = drho_w;
            out.acc_wall = acc_w;
            out.max_pi = max_pi;
        }
        (out, pairs)
    }
}

/// The 2D blocks with AVX2 intrinsics (the δ form, and the standard form from the records'
/// m_j and p_j/ρ_j²): op for op the lane-array code above.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Consts, DIFF_COMPUTE, GradAcc, LANES, Lane, Neighbours, Rec, StageAcc};
    use std::arch::x86_64::*;

    /// The neighbours `idx` of particle i as lanes: (rx, ry, ux, uy) relative to i and
    /// (ρ − ρ0, V, ½gx, ½gy); lanes `n..` are padding at r = (far, 0).
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn load(
        pack: &[Rec<2>],
        idx: &[u32; LANES],
        n: usize,
        me: [__m256d; 4],
        far: __m256d,
    ) -> ([__m256d; 4], [__m256d; 4]) {
        let p = pack.as_ptr() as *const f64;
        // 128-bit halves of records (l, l + 2) side by side, then unpacked: the transpose
        // needs no lane-crossing shuffle (those would all queue on one port)
        let mut pairs = [_mm256_setzero_pd(); 8];
        for (l, w) in [
            (0, 0),
            (1, 0),
            (0, 2),
            (1, 2),
            (0, 4),
            (1, 4),
            (0, 6),
            (1, 6),
        ]
        .into_iter()
        .enumerate()
        {
            let (ja, jc) = (idx[w.0] as usize, idx[w.0 + 2] as usize);
            debug_assert!(ja < pack.len() && jc < pack.len());
            // SAFETY: every index of a neighbour list (and the padding index i) is < pack.len(),
            // and each record holds 8 f64
            unsafe {
                pairs[l] = _mm256_loadu2_m128d(p.add(8 * jc + w.1), p.add(8 * ja + w.1));
            }
        }
        let t = |ac: __m256d, bd: __m256d| (_mm256_unpacklo_pd(ac, bd), _mm256_unpackhi_pd(ac, bd));
        let (x, y) = t(pairs[0], pairs[1]);
        let (ux, uy) = t(pairs[2], pairs[3]);
        let (dr, v) = t(pairs[4], pairs[5]);
        let (gx, gy) = t(pairs[6], pairs[7]);
        let a = [x, y, ux, uy];
        let b = [dr, v, gx, gy];
        let mut r = [
            _mm256_sub_pd(a[0], me[0]),
            _mm256_sub_pd(a[1], me[1]),
            _mm256_sub_pd(a[2], me[2]),
            _mm256_sub_pd(a[3], me[3]),
        ];
        if n < LANES {
            // lanes n.. → r = (far, 0)
            let lane = _mm256_set_pd(3.0, 2.0, 1.0, 0.0);
            let pad = _mm256_cmp_pd::<_CMP_GE_OQ>(lane, _mm256_set1_pd(n as f64));
            r[0] = _mm256_blendv_pd(r[0], far, pad);
            r[1] = _mm256_blendv_pd(r[1], _mm256_setzero_pd(), pad);
        }
        (r, b)
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn store(v: __m256d) -> Lane {
        let mut a = [0.0; LANES];
        // SAFETY: `a` holds 4 f64
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), v) };
        a
    }

    /// r² and the inside mask (r² < (2h)²), or None if every lane is outside the support: such
    /// a block adds only zeros to the sums, so skipping it changes no bit (the sums start at +0
    /// and so are never −0, and x + ±0 = x). The lists put the skin shell last
    /// ([`crate::neighbors::NeighborList`]), which makes such blocks common.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn support(c: &Consts, rx: __m256d, ry: __m256d) -> Option<(__m256d, __m256d)> {
        let r2 = _mm256_add_pd(_mm256_mul_pd(rx, rx), _mm256_mul_pd(ry, ry));
        let ok = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, _mm256_set1_pd(c.s2));
        if _mm256_movemask_pd(ok) == 0 {
            None
        } else {
            Some((r2, ok))
        }
    }

    /// (F/α_F masked, inside as 0/1) from [`support`].
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn kernel_f(c: &Consts, r2: __m256d, ok: __m256d) -> (__m256d, __m256d) {
        let q = _mm256_mul_pd(_mm256_sqrt_pd(r2), _mm256_set1_pd(c.half_inv_h));
        let t = _mm256_sub_pd(_mm256_set1_pd(1.0), q);
        let fl = _mm256_mul_pd(_mm256_mul_pd(t, t), t);
        let f = _mm256_and_pd(fl, ok);
        let inside = _mm256_and_pd(_mm256_set1_pd(1.0), ok);
        (f, inside)
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn me_of(pack: &[Rec<2>], i: usize) -> [__m256d; 4] {
        let m = &pack[i];
        [
            _mm256_set1_pd(m.x[0]),
            _mm256_set1_pd(m.x[1]),
            _mm256_set1_pd(m.u[0]),
            _mm256_set1_pd(m.u[1]),
        ]
    }

    /// Visit `list` in blocks with padding index `i`.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn blocks(list: Neighbours<'_>, i: usize, mut f: impl FnMut(&[u32; LANES], usize)) {
        for_each_block!(list, i, |idx, n, _pad| { f(idx, n) });
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn gradient(
        c: &Consts,
        list: Neighbours<'_>,
        pack: &[Rec<2>],
        i: usize,
    ) -> GradAcc<2> {
        let me = me_of(pack, i);
        let far = _mm256_set1_pd(c.far);
        let dri = _mm256_set1_pd(pack[i].dr);
        let z = _mm256_setzero_pd();
        let (mut lxx, mut lxy, mut lyy, mut rx_, mut ry_, mut cnt) = (z, z, z, z, z, z);
        blocks(list, i, |idx, n| {
            // SAFETY: indices of the list are valid (see `load`)
            let (r, b) = unsafe { load(pack, idx, n, me, far) };
            let Some((r2, ok)) = support(c, r[0], r[1]) else {
                return;
            };
            let (f, inside) = kernel_f(c, r2, ok);
            let fv = _mm256_mul_pd(f, b[1]);
            let (fx, fy) = (_mm256_mul_pd(r[0], fv), _mm256_mul_pd(r[1], fv));
            let dj = _mm256_sub_pd(b[0], dri);
            lxx = _mm256_add_pd(lxx, _mm256_mul_pd(r[0], fx));
            lxy = _mm256_add_pd(lxy, _mm256_mul_pd(r[1], fx));
            rx_ = _mm256_add_pd(rx_, _mm256_mul_pd(fx, dj));
            lyy = _mm256_add_pd(lyy, _mm256_mul_pd(r[1], fy));
            ry_ = _mm256_add_pd(ry_, _mm256_mul_pd(fy, dj));
            cnt = _mm256_add_pd(cnt, inside);
        });
        let zero = [0.0; LANES];
        GradAcc {
            linv: [[store(lxx), store(lxy)], [zero, store(lyy)]],
            raw: [store(rx_), store(ry_)],
            cnt: store(cnt),
        }
    }

    /// The form's continuity term, added to `div`, and its momentum coefficient (the lane arrays'
    /// `coef`), from u_ji·r_ji, F, F V_j, j's (ρ − ρ0, slot gh[0], slot gh[1]) and i's ρ − ρ0 and
    /// p_i/ρ_i². δ form (eq 3; docs/physics.md §3): u_ji·r_ji F V_j and (ρ_j − ρ0 + ρ_i − ρ0) F V_j.
    /// Standard form (eq 1, §3), from the records' m_j and c0²(ρ_j − ρ0)/ρ_j²: u_ji·r_ji m_j F and
    /// (p_j/ρ_j² + p_i/ρ_i²) m_j F. The signs and the constant factors are applied per particle
    /// in `StageKernel::run`.
    #[inline]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn form_terms<const DELTA_FORM: bool>(
        ur: __m256d,
        f: __m256d,
        fv: __m256d,
        [drj, mj, pj_rho2]: [__m256d; 3],
        dri: __m256d,
        pi_rho2: __m256d,
        div: &mut __m256d,
    ) -> __m256d {
        if DELTA_FORM {
            *div = _mm256_add_pd(*div, _mm256_mul_pd(ur, fv));
            _mm256_mul_pd(_mm256_add_pd(drj, dri), fv)
        } else {
            let mf = _mm256_mul_pd(mj, f);
            *div = _mm256_add_pd(*div, _mm256_mul_pd(ur, mf));
            _mm256_mul_pd(_mm256_add_pd(pj_rho2, pi_rho2), mf)
        }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn stage<const DIFF: u8, const VISC: bool, const DELTA_FORM: bool>(
        c: &Consts,
        list: Neighbours<'_>,
        pack: &[Rec<2>],
        i: usize,
    ) -> StageAcc<2> {
        let me = me_of(pack, i);
        let far = _mm256_set1_pd(c.far);
        let dri = _mm256_set1_pd(pack[i].dr);
        let pi_rho2 = _mm256_set1_pd(super::standard_pi_rho2(c, pack[i].dr));
        let (kv, eta2) = (_mm256_set1_pd(c.k_visc), _mm256_set1_pd(c.eta2));
        let (gix, giy) = (_mm256_set1_pd(pack[i].gh[0]), _mm256_set1_pd(pack[i].gh[1]));
        let sign = _mm256_set1_pd(-0.0);
        let z = _mm256_setzero_pd();
        let (mut div, mut apx, mut apy, mut avx, mut avy, mut dsum, mut mpi, mut cnt) =
            (z, z, z, z, z, z, z, z);
        blocks(list, i, |idx, n| {
            // SAFETY: indices of the list are valid (see `load`)
            let (r, b) = unsafe { load(pack, idx, n, me, far) };
            let Some((r2, ok)) = support(c, r[0], r[1]) else {
                return;
            };
            let (f, inside) = kernel_f(c, r2, ok);
            let fv = _mm256_mul_pd(f, b[1]);
            let ur = _mm256_add_pd(_mm256_mul_pd(r[2], r[0]), _mm256_mul_pd(r[3], r[1]));
            let coef =
                form_terms::<DELTA_FORM>(ur, f, fv, [b[0], b[2], b[3]], dri, pi_rho2, &mut div);
            apx = _mm256_add_pd(apx, _mm256_mul_pd(r[0], coef));
            apy = _mm256_add_pd(apy, _mm256_mul_pd(r[1], coef));
            if VISC {
                let cv = _mm256_mul_pd(_mm256_div_pd(ur, r2), fv);
                let m = _mm256_mul_pd(
                    _mm256_div_pd(
                        _mm256_mul_pd(kv, _mm256_andnot_pd(sign, ur)),
                        _mm256_add_pd(r2, eta2),
                    ),
                    inside,
                );
                mpi = _mm256_max_pd(m, mpi);
                avx = _mm256_add_pd(avx, _mm256_mul_pd(r[0], cv));
                avy = _mm256_add_pd(avy, _mm256_mul_pd(r[1], cv));
            }
            if DIFF == DIFF_COMPUTE {
                let gr = _mm256_add_pd(
                    _mm256_mul_pd(_mm256_add_pd(gix, b[2]), r[0]),
                    _mm256_mul_pd(_mm256_add_pd(giy, b[3]), r[1]),
                );
                let psi = _mm256_sub_pd(_mm256_sub_pd(b[0], dri), gr);
                dsum = _mm256_add_pd(dsum, _mm256_mul_pd(psi, fv));
            }
            cnt = _mm256_add_pd(cnt, inside);
        });
        StageAcc {
            div: store(div),
            ap: [store(apx), store(apy)],
            av: [store(avx), store(avy)],
            dsum: store(dsum),
            max_pi: store(mpi),
            cnt: store(cnt),
        }
    }
}

/// The 3D blocks with AVX2 intrinsics (both forms): op for op the lane-array code above (as the 2D
/// module; a 3D record is 16 f64, of which 11 are fields).
#[cfg(target_arch = "x86_64")]
mod avx2_3d {
    use super::avx2::{blocks, form_terms, kernel_f, store};
    use super::{Consts, DIFF_COMPUTE, GradAcc, LANES, Neighbours, Rec, StageAcc};
    use std::arch::x86_64::*;

    /// f64 slots of one 3D record.
    const SLOTS: usize = std::mem::size_of::<Rec<3>>() / 8;

    /// The neighbours `idx` of particle i as lanes: r (3) and u (3) relative to i, then
    /// ρ − ρ0, V and ½g (3); lanes `n..` are padding at r = (far, 0, 0).
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn load(
        pack: &[Rec<3>],
        idx: &[u32; LANES],
        n: usize,
        me: &[__m256d; 6],
        far: __m256d,
    ) -> ([__m256d; 6], [__m256d; 5]) {
        let p = pack.as_ptr() as *const f64;
        // 128-bit halves of records (l, l + 2) side by side, unpacked into fields w, w + 1
        // (w = 9 reads ½g_y, ½g_z: every slot read is a field, none is padding)
        let mut f = [_mm256_setzero_pd(); 12];
        for (k, w) in [0usize, 2, 4, 6, 8, 9].into_iter().enumerate() {
            let (ja, jb) = (idx[0] as usize, idx[1] as usize);
            let (jc, jd) = (idx[2] as usize, idx[3] as usize);
            debug_assert!(ja.max(jb).max(jc).max(jd) < pack.len());
            // SAFETY: every index of a neighbour list (and the padding index i) is
            // < pack.len(), and slots w, w + 1 ≤ 10 are fields of the record
            let (ac, bd) = unsafe {
                (
                    _mm256_loadu2_m128d(p.add(SLOTS * jc + w), p.add(SLOTS * ja + w)),
                    _mm256_loadu2_m128d(p.add(SLOTS * jd + w), p.add(SLOTS * jb + w)),
                )
            };
            f[2 * k] = _mm256_unpacklo_pd(ac, bd);
            f[2 * k + 1] = _mm256_unpackhi_pd(ac, bd);
        }
        // fields 0..10 are f[0..10]; f[10] (w = 9's low half) repeats field 9, f[11] is 10
        let mut r = [
            _mm256_sub_pd(f[0], me[0]),
            _mm256_sub_pd(f[1], me[1]),
            _mm256_sub_pd(f[2], me[2]),
            _mm256_sub_pd(f[3], me[3]),
            _mm256_sub_pd(f[4], me[4]),
            _mm256_sub_pd(f[5], me[5]),
        ];
        if n < LANES {
            let lane = _mm256_set_pd(3.0, 2.0, 1.0, 0.0);
            let pad = _mm256_cmp_pd::<_CMP_GE_OQ>(lane, _mm256_set1_pd(n as f64));
            r[0] = _mm256_blendv_pd(r[0], far, pad);
            r[1] = _mm256_blendv_pd(r[1], _mm256_setzero_pd(), pad);
            r[2] = _mm256_blendv_pd(r[2], _mm256_setzero_pd(), pad);
        }
        (r, [f[6], f[7], f[8], f[9], f[11]])
    }

    /// r² = (x² + y²) + z² and the inside mask, or None if every lane is outside the support
    /// (see the 2D module's `support`).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn support(c: &Consts, r: &[__m256d; 6]) -> Option<(__m256d, __m256d)> {
        let r2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(r[0], r[0]), _mm256_mul_pd(r[1], r[1])),
            _mm256_mul_pd(r[2], r[2]),
        );
        let ok = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, _mm256_set1_pd(c.s2));
        if _mm256_movemask_pd(ok) == 0 {
            None
        } else {
            Some((r2, ok))
        }
    }

    /// (a0 b0 + a1 b1) + a2 b2, the order of `dot_lanes`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn dot(a: [__m256d; 3], b: [__m256d; 3]) -> __m256d {
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(a[0], b[0]), _mm256_mul_pd(a[1], b[1])),
            _mm256_mul_pd(a[2], b[2]),
        )
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn me_of(pack: &[Rec<3>], i: usize) -> [__m256d; 6] {
        let m = &pack[i];
        [
            _mm256_set1_pd(m.x[0]),
            _mm256_set1_pd(m.x[1]),
            _mm256_set1_pd(m.x[2]),
            _mm256_set1_pd(m.u[0]),
            _mm256_set1_pd(m.u[1]),
            _mm256_set1_pd(m.u[2]),
        ]
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn gradient(
        c: &Consts,
        list: Neighbours<'_>,
        pack: &[Rec<3>],
        i: usize,
    ) -> GradAcc<3> {
        let me = me_of(pack, i);
        let far = _mm256_set1_pd(c.far);
        let dri = _mm256_set1_pd(pack[i].dr);
        let z = _mm256_setzero_pd();
        // L⁻¹ upper triangle (xx, xy, xz, yy, yz, zz), raw (3), count
        let mut l = [z; 6];
        let mut raw = [z; 3];
        let mut cnt = z;
        blocks(list, i, |idx, n| {
            // SAFETY: indices of the list are valid (see `load`)
            let (r, b) = unsafe { load(pack, idx, n, &me, far) };
            let Some((r2, ok)) = support(c, &r) else {
                return;
            };
            let (f, inside) = kernel_f(c, r2, ok);
            let fv = _mm256_mul_pd(f, b[1]);
            let rf = [
                _mm256_mul_pd(r[0], fv),
                _mm256_mul_pd(r[1], fv),
                _mm256_mul_pd(r[2], fv),
            ];
            let dj = _mm256_sub_pd(b[0], dri);
            l[0] = _mm256_add_pd(l[0], _mm256_mul_pd(r[0], rf[0]));
            l[1] = _mm256_add_pd(l[1], _mm256_mul_pd(r[1], rf[0]));
            l[2] = _mm256_add_pd(l[2], _mm256_mul_pd(r[2], rf[0]));
            l[3] = _mm256_add_pd(l[3], _mm256_mul_pd(r[1], rf[1]));
            l[4] = _mm256_add_pd(l[4], _mm256_mul_pd(r[2], rf[1]));
            l[5] = _mm256_add_pd(l[5], _mm256_mul_pd(r[2], rf[2]));
            for k in 0..3 {
                raw[k] = _mm256_add_pd(raw[k], _mm256_mul_pd(rf[k], dj));
            }
            cnt = _mm256_add_pd(cnt, inside);
        });
        let zero = [0.0; LANES];
        GradAcc {
            linv: [
                [store(l[0]), store(l[1]), store(l[2])],
                [zero, store(l[3]), store(l[4])],
                [zero, zero, store(l[5])],
            ],
            raw: [store(raw[0]), store(raw[1]), store(raw[2])],
            cnt: store(cnt),
        }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn stage<const DIFF: u8, const VISC: bool, const DELTA_FORM: bool>(
        c: &Consts,
        list: Neighbours<'_>,
        pack: &[Rec<3>],
        i: usize,
    ) -> StageAcc<3> {
        let me = me_of(pack, i);
        let far = _mm256_set1_pd(c.far);
        let dri = _mm256_set1_pd(pack[i].dr);
        let pi_rho2 = _mm256_set1_pd(super::standard_pi_rho2(c, pack[i].dr));
        let (kv, eta2) = (_mm256_set1_pd(c.k_visc), _mm256_set1_pd(c.eta2));
        let gi = pack[i].gh.map(|g| _mm256_set1_pd(g));
        let sign = _mm256_set1_pd(-0.0);
        let z = _mm256_setzero_pd();
        let (mut div, mut dsum, mut mpi, mut cnt) = (z, z, z, z);
        let (mut ap, mut av) = ([z; 3], [z; 3]);
        blocks(list, i, |idx, n| {
            // SAFETY: indices of the list are valid (see `load`)
            let (r, b) = unsafe { load(pack, idx, n, &me, far) };
            let Some((r2, ok)) = support(c, &r) else {
                return;
            };
            let (f, inside) = kernel_f(c, r2, ok);
            let rr = [r[0], r[1], r[2]];
            let fv = _mm256_mul_pd(f, b[1]);
            let ur = dot([r[3], r[4], r[5]], rr);
            let coef =
                form_terms::<DELTA_FORM>(ur, f, fv, [b[0], b[2], b[3]], dri, pi_rho2, &mut div);
            for k in 0..3 {
                ap[k] = _mm256_add_pd(ap[k], _mm256_mul_pd(rr[k], coef));
            }
            if VISC {
                let cv = _mm256_mul_pd(_mm256_div_pd(ur, r2), fv);
                let m = _mm256_mul_pd(
                    _mm256_div_pd(
                        _mm256_mul_pd(kv, _mm256_andnot_pd(sign, ur)),
                        _mm256_add_pd(r2, eta2),
                    ),
                    inside,
                );
                mpi = _mm256_max_pd(m, mpi);
                for k in 0..3 {
                    av[k] = _mm256_add_pd(av[k], _mm256_mul_pd(rr[k], cv));
                }
            }
            if DIFF == DIFF_COMPUTE {
                let gs = [
                    _mm256_add_pd(gi[0], b[2]),
                    _mm256_add_pd(gi[1], b[3]),
                    _mm256_add_pd(gi[2], b[4]),
                ];
                let psi = _mm256_sub_pd(_mm256_sub_pd(b[0], dri), dot(gs, rr));
                dsum = _mm256_add_pd(dsum, _mm256_mul_pd(psi, fv));
            }
            cnt = _mm256_add_pd(cnt, inside);
        });
        StageAcc {
            div: store(div),
            ap: [store(ap[0]), store(ap[1]), store(ap[2])],
            av: [store(av[0]), store(av[1]), store(av[2])],
            dsum: store(dsum),
            max_pi: store(mpi),
            cnt: store(cnt),
        }
    }
}
