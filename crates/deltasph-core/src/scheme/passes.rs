//! The two passes, each pair term written once: generic over the lanes ([`Lanes`]: plain Rust
//! or AVX2, `lane.rs`) and the dimension, instantiated for every level and for 2D and 3D.
//!
//! The neighbours of particle i are taken [`LANES`] at a time ([`for_each_block!`]): their
//! records are loaded into lanes relative to i, every term is computed for all lanes without a
//! per-lane branch (a neighbour outside the support gets F = 0, a padding lane sits at r = 4h; a
//! block with every lane outside is skipped, which changes no bit: the sums start at +0, so are
//! never −0, and x + ±0 = x) and summed into per-lane accumulators, which are reduced in a fixed
//! order at the end. The constant factors α_F, c0² and K are applied to the sums, once per
//! particle. The tail (wall images) is visited the same way, into accumulators of its own.
//!
//! The levels perform the same IEEE operations in the same order, so their results are
//! bit-identical, and for any thread count (crates/deltasph-core/tests/integration/simd.rs); they equal the
//! one-neighbour-at-a-time [`super::reference`] to round-off (a different summation order, and
//! V_j = m_j/ρ_j rounded once).

use super::lane::{Lanes, Me, Nbrs, Portable, dot, hmax, hsum};
use super::visit::{GapBuffer, decoded, for_each_block};
use super::{DIFF_COMPUTE, DIFF_FROZEN, Physics, RENORMALIZATION_GUARD, StageOut, viscous_k};
use crate::boundary::Tail;
use crate::math::{Matrix, Real, Vector};
use crate::neighbors::{NeighborList, Neighbours};
use crate::record::Rec;
use crate::simd::Level;
use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
use super::lane::Avx2;
use super::lane::LANES;

/// Particles per rayon task.
const TASK: usize = 128;

/// One particle's work in a pass, at the lanes `L`.
pub(super) trait Kernel: Sync {
    type Out: Send;
    /// The output for particle `i` and its number of neighbours inside the support.
    fn run<L: Lanes>(&self, i: usize) -> (Self::Out, u32);
}

#[inline(always)]
fn run_task<L: Lanes, K: Kernel>(k: &K, start: usize, out: &mut [K::Out]) -> u64 {
    let mut pairs = 0u64;
    for (m, o) in out.iter_mut().enumerate() {
        let (v, n) = k.run::<L>(start + m);
        *o = v;
        pairs += n as u64;
    }
    pairs
}

/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_task_avx2<K: Kernel>(k: &K, start: usize, out: &mut [K::Out]) -> u64 {
    run_task::<Avx2, K>(k, start, out)
}

/// Run `k` for every particle (in parallel tasks of [`TASK`] particles) at `level`, returning
/// the pairs.
pub(super) fn run_pass<K: Kernel>(level: Level, k: &K, out: &mut [K::Out]) -> u64 {
    out.par_chunks_mut(TASK)
        .enumerate()
        .map(|(c, chunk)| {
            let start = c * TASK;
            match level {
                // SAFETY: a `Workspace` holds `Avx2` only if this CPU has AVX2.
                #[cfg(target_arch = "x86_64")]
                Level::Avx2 => unsafe { run_task_avx2(k, start, chunk) },
                _ => run_task::<Portable, K>(k, start, chunk),
            }
        })
        .sum()
}

/// The constants of a pass, copied out of [`Physics`] once so that the lane loops see plain
/// locals (the same operations in the same order as [`crate::kernel::Wendland::f`] and
/// [`Physics::pressure`]).
#[derive(Clone, Copy)]
pub(crate) struct Consts {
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
    /// The background pressure p_b and 2p_b/c0² (docs/physics.md §13; 0 without one).
    pub(crate) p_b: Real,
    pb2: Real,
    /// Morris's viscous form (docs/physics.md §15) instead of Monaghan's.
    pub(crate) morris: bool,
}

impl Consts {
    pub(crate) fn new<const D: usize>(phys: &Physics<D>) -> Self {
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
            p_b: phys.p_b,
            pb2: 2.0 * phys.p_b / (phys.c0 * phys.c0),
            morris: phys.viscous_form == super::ViscousForm::Morris,
        }
    }
}

/// p_i/ρ_i² of the standard form (eq 1, p = c0²(ρ − ρ0)) from ρ_i − ρ0: c0²(ρ_i − ρ0)/ρ_i², for
/// the target of the stage pass and the neighbours' records
/// ([`super::workspace::write_standard_terms`]), so both share their bits.
#[inline(always)]
pub(super) fn standard_pi_rho2(c: &Consts, dr: Real) -> Real {
    let rho = dr + c.rho0;
    if c.p_b == 0.0 {
        c.c02 * dr / (rho * rho)
    } else {
        (c.c02 * dr + c.p_b) / (rho * rho)
    }
}

/// The records `idx` of `cand` relative to `me`, r², the masked kernel F/α_F = (1 − r/(2h))³
/// for every lane (0 outside the support) and the inside mask as 0/1; None if every lane is
/// outside the support.
#[inline(always)]
fn load_inside<L: Lanes, const D: usize>(
    c: &Consts,
    me: &Me<L, D>,
    cand: &[Rec<D>],
    idx: &[u32; LANES],
    n: usize,
) -> Option<(Nbrs<L, D>, L, L, L)> {
    let b = L::load(me, cand, idx, n, L::splat(c.far));
    let r2 = dot(&b.r, &b.r);
    let ok = r2.lt(L::splat(c.s2));
    if L::none(ok) {
        return None;
    }
    // F = α_F (1 − r/(2h))³ (kernel.rs)
    let t = L::splat(1.0) - r2.sqrt() * L::splat(c.half_inv_h);
    let f = (t * t * t).masked(ok);
    let inside = L::splat(1.0).masked(ok);
    Some((b, r2, f, inside))
}

/// Per-lane sums of the gradient pass (L⁻¹ in its upper triangle).
struct GradAcc<L, const D: usize> {
    linv: [[L; D]; D],
    raw: [L; D],
    cnt: L,
}

impl<L: Lanes, const D: usize> GradAcc<L, D> {
    #[inline(always)]
    fn zero() -> Self {
        let z = L::splat(0.0);
        GradAcc {
            linv: [[z; D]; D],
            raw: [z; D],
            cnt: z,
        }
    }

    /// One block of candidates (eq 5): with rf = r_ji F_ij V_j/α_F, L⁻¹ += r_ji ⊗ rf and
    /// raw += (ρ_j − ρ_i) rf.
    #[inline(always)]
    fn add(&mut self, c: &Consts, me: &Me<L, D>, cand: &[Rec<D>], idx: &[u32; LANES], n: usize) {
        let Some((b, _, f, inside)) = load_inside(c, me, cand, idx, n) else {
            return;
        };
        let fv = f * b.v;
        let rf: [L; D] = std::array::from_fn(|p| b.r[p] * fv);
        let dj = b.dr - me.dr;
        for p in 0..D {
            for q in p..D {
                self.linv[p][q] = self.linv[p][q] + b.r[q] * rf[p];
            }
            self.raw[p] = self.raw[p] + rf[p] * dj;
        }
        self.cnt = self.cnt + inside;
    }
}

/// Pass A: L_i and ⟨∇ρ⟩^L_i (eq 5); see [`Physics::renormalized_gradient`].
pub(super) struct GradientKernel<'a, const D: usize> {
    pub c: Consts,
    pub nb: &'a NeighborList<D>,
    pub pack: &'a [Rec<D>],
    /// The filled tails (one per boundary; none without boundaries).
    pub tails: &'a [Tail<D>],
}

impl<const D: usize> Kernel for GradientKernel<'_, D> {
    type Out = Vector<D>;

    #[inline(always)]
    fn run<L: Lanes>(&self, i: usize) -> (Vector<D>, u32) {
        let c = &self.c;
        let me = Me::<L, D>::of(&self.pack[i]);
        let mut buf = GapBuffer::new();
        let nb = decoded(self.nb.of(i), &mut buf);
        let mut a = GradAcc::zero();
        for_each_block!(nb, i, |idx, n| a.add(c, &me, self.pack, idx, n));
        // the tails' sums (None if i has no tail neighbour)
        let mut w: Option<GradAcc<L, D>> = None;
        for t in self.tails {
            let list = t.of(i);
            let Some(&pad) = list.first() else { continue };
            let w = w.get_or_insert_with(GradAcc::zero);
            for_each_block!(Neighbours::Wide(list), pad as usize, |idx, n| w
                .add(c, &me, &t.recs, idx, n));
        }
        let mut linv = Matrix::<D>::ZERO;
        let mut raw = Vector::<D>::ZERO;
        let alpha = c.alpha_f;
        // the tail's sums join the fluid's (images are neighbours like any other)
        let both = |f: L, t: Option<L>| match t {
            Some(t) => hsum(f.to_array()) + hsum(t.to_array()),
            None => hsum(f.to_array()),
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

/// Per-lane sums of the stage pass.
#[derive(Clone, Copy)]
struct StageAcc<L, const D: usize> {
    div: L,
    ap: [L; D],
    av: [L; D],
    dsum: L,
    max_pi: L,
    cnt: L,
}

impl<L: Lanes, const D: usize> StageAcc<L, D> {
    #[inline(always)]
    fn zero() -> Self {
        let z = L::splat(0.0);
        StageAcc {
            div: z,
            ap: [z; D],
            av: [z; D],
            dsum: z,
            max_pi: z,
            cnt: z,
        }
    }

    /// One block of candidates `idx` of `cand` (the fluid records, or the tail's), every term of
    /// the stage for the pair (i, j) in one place. The sums are taken without the constant
    /// factors α_F (of F), c0² (of the pressure in the δ form) and K (of π_ij), which
    /// [`StageKernel::run`] applies once per particle. `pi_rho2` is p_i/ρ_i² (standard form).
    /// With `VISC_U` the viscous term uses the candidates' own viscous velocities `uv` (no-slip
    /// images) instead of their velocities; with `MORRIS` it is Morris's F_ij u_ji V_j
    /// (docs/physics.md §15) instead of π_ij ∇_iW_ij V_j. In the δ form `pi_rho2` is
    /// (p_i − p_b)/c0² + 2p_b/c0² = ρ_i − ρ0 + 2p_b/c0² (the target's share of (p_j + p_i)/c0²).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn add<
        const DELTA_FORM: bool,
        const DIFF: u8,
        const VISC: bool,
        const VISC_U: bool,
        const MORRIS: bool,
    >(
        &mut self,
        c: &Consts,
        me: &Me<L, D>,
        pi_rho2: L,
        cand: &[Rec<D>],
        uv: &[[Real; D]],
        idx: &[u32; LANES],
        n: usize,
    ) {
        let Some((b, r2, f, inside)) = load_inside(c, me, cand, idx, n) else {
            return;
        };
        let fv = f * b.v; // F_ij V_j
        let ur = dot(&b.u, &b.r); // u_ji·r_ji
        let coef = if DELTA_FORM {
            self.div = self.div + ur * fv; // eq 3, continuity: u_ji·∇_iW_ij V_j
            (b.dr + pi_rho2) * fv // (p_j + p_i) F_ij V_j / c0²
        } else {
            // the records' gradient slots hold m_j and p_j/ρ_j² in this form
            let mf = b.gh[0] * f;
            self.div = self.div + ur * mf; // eq 1, continuity: m_j u_ji·∇_iW_ij
            (b.gh[1] + pi_rho2) * mf // (p_j/ρ_j² + p_i/ρ_i²) m_j F_ij
        };
        for k in 0..D {
            self.ap[k] = self.ap[k] + b.r[k] * coef; // eq 1 / eq 3, momentum (∇_iW_ij = F_ij r_ji)
        }
        if VISC {
            // π_ij = K u_ji·r_ji/|r_ji|² (eq 2); the time-step bound uses π_ij regularized with
            // η² = 0.01h² (see terms::viscous_bound)
            // u^ν_j − u_i (the images' viscous velocities) or u_ji
            let du: [L; D] = if VISC_U {
                let uvj = L::gather_vec(uv, idx);
                std::array::from_fn(|k| uvj[k] - me.u[k])
            } else {
                b.u
            };
            let urv = if VISC_U { dot(&du, &b.r) } else { ur };
            let m = L::splat(c.k_visc) * urv.abs() / (r2 + L::splat(c.eta2)) * inside;
            self.max_pi = m.max(self.max_pi);
            if MORRIS {
                // Morris: F_ij (u_j − u_i) V_j
                for k in 0..D {
                    self.av[k] = self.av[k] + du[k] * fv;
                }
            } else {
                let cv = urv / r2 * fv;
                for k in 0..D {
                    self.av[k] = self.av[k] + b.r[k] * cv;
                }
            }
        }
        if DIFF == DIFF_COMPUTE {
            // ψ_ji = (ρ_j − ρ_i) − ½(⟨∇ρ⟩^L_i + ⟨∇ρ⟩^L_j)·r_ji (eq 5), with the halves stored
            let gs: [L; D] = std::array::from_fn(|k| me.gh[k] + b.gh[k]);
            let psi = (b.dr - me.dr) - dot(&gs, &b.r);
            self.dsum = self.dsum + psi * fv; // eq 4
        }
        self.cnt = self.cnt + inside;
    }
}

/// Pass B: rates and powers of one stage; see [`Physics::stage`].
pub(super) struct StageKernel<
    'a,
    const D: usize,
    const DELTA_FORM: bool,
    const DIFF: u8,
    const VISC: bool,
    const MORRIS: bool,
> {
    pub phys: &'a Physics<D>,
    pub c: Consts,
    pub nb: &'a NeighborList<D>,
    /// The packed records (in the standard form with m and p/ρ² in the gradient slots).
    pub pack: &'a [Rec<D>],
    pub frozen: &'a [Real],
    /// The filled tails (one per boundary): their sums are kept apart (the boundary part of
    /// the rates, [`StageOut::drho_wall`], [`StageOut::acc_wall`]).
    pub tails: &'a [Tail<D>],
}

impl<const D: usize, const DELTA_FORM: bool, const DIFF: u8, const VISC: bool, const MORRIS: bool>
    Kernel for StageKernel<'_, D, DELTA_FORM, DIFF, VISC, MORRIS>
{
    type Out = StageOut<D>;

    #[inline(always)]
    fn run<L: Lanes>(&self, i: usize) -> (StageOut<D>, u32) {
        let phys = self.phys;
        let c = &self.c;
        let rec = &self.pack[i];
        let me = Me::<L, D>::of(rec);
        // (the δ form: the target's share of (p_j + p_i)/c0², see `StageAcc::add`)
        let pi_rho2 = L::splat(if DELTA_FORM {
            if c.pb2 == 0.0 { rec.dr } else { rec.dr + c.pb2 }
        } else {
            standard_pi_rho2(c, rec.dr)
        });
        let mut buf = GapBuffer::new();
        let nb = decoded(self.nb.of(i), &mut buf);
        let mut a = StageAcc::<L, D>::zero();
        for_each_block!(nb, i, |idx, n| a
            .add::<DELTA_FORM, DIFF, VISC, false, MORRIS>(
                c,
                &me,
                pi_rho2,
                self.pack,
                &[],
                idx,
                n
            ));
        // the tails' sums (None if i has no tail neighbour)
        let mut w: Option<StageAcc<L, D>> = None;
        for t in self.tails {
            let list = t.of(i);
            let Some(&pad) = list.first() else { continue };
            let w = w.get_or_insert_with(StageAcc::zero);
            let (recs, uv, pad) = (&t.recs[..], &t.u_visc[..], pad as usize);
            if VISC && !uv.is_empty() {
                for_each_block!(Neighbours::Wide(list), pad, |idx, n| w
                    .add::<DELTA_FORM, DIFF, VISC, true, MORRIS>(
                        c, &me, pi_rho2, recs, uv, idx, n
                    ));
            } else {
                for_each_block!(Neighbours::Wide(list), pad, |idx, n| w
                    .add::<DELTA_FORM, DIFF, VISC, false, MORRIS>(
                        c, &me, pi_rho2, recs, uv, idx, n
                    ));
            }
        }
        let (ri, rhoi) = (Vector(rec.x), rec.rho(c.rho0));
        let s = |x: L| hsum(x.to_array());
        // the constant factors the block sums leave out (see `StageAcc::add`)
        let alpha = c.alpha_f;
        let ap_scale = if DELTA_FORM { alpha * c.c02 } else { alpha };
        // the rates of one set of sums: (dρ/dt without 𝒟, du/dt of the pressure, the viscous
        // part of du/dt)
        let rates = |a: &StageAcc<L, D>| {
            let div = s(a.div) * alpha;
            let mut ap = Vector::<D>::ZERO;
            let mut av = Vector::<D>::ZERO;
            for k in 0..D {
                ap[k] = s(a.ap[k]) * ap_scale;
                // (Morris: 2ν Σ F_ij u_ji V_j, docs/physics.md §15)
                av[k] = s(a.av[k]) * (alpha * if MORRIS { 2.0 } else { c.k_visc });
            }
            let acc_visc = if VISC {
                if MORRIS {
                    av * (phys.mu / c.rho0)
                } else {
                    av * (phys.mu / rhoi) // (μ/ρ_i) Σ π_ij ∇_iW_ij V_j (eq 1 and 3)
                }
            } else {
                Vector::ZERO
            };
            if DELTA_FORM {
                (-rhoi * div, ap * (-1.0 / rhoi), acc_visc)
            } else {
                (-div, -ap, acc_visc)
            }
        };
        // 𝒟_i = 2 Σ_j ψ_ji F_ij V_j (eq 4), images included
        let d_i = match DIFF {
            DIFF_COMPUTE => match &w {
                Some(w) => (s(a.dsum) + s(w.dsum)) * (2.0 * alpha),
                None => s(a.dsum) * (2.0 * alpha),
            },
            DIFF_FROZEN => self.frozen[i],
            _ => 0.0,
        };
        let dhc = phys.delta * phys.kernel.h() * phys.c0;
        let (div_rate, acc_p, acc_visc) = rates(&a);
        let drho = if DELTA_FORM {
            div_rate + dhc * d_i
        } else {
            div_rate
        };
        let mut out = StageOut {
            drho,
            acc: acc_p + acc_visc + phys.body.force(ri),
            acc_visc,
            diffusion: d_i,
            max_pi: hmax(a.max_pi.to_array()),
            ..Default::default()
        };
        let mut pairs = s(a.cnt) as u32;
        if let Some(w) = w {
            // the wall part: the same terms over the images (eq 9 and 13 take them apart)
            let (drho_w, acc_pw, acc_vw) = rates(&w);
            let acc_w = if VISC { acc_pw + acc_vw } else { acc_pw };
            pairs += s(w.cnt) as u32;
            out.drho = drho + drho_w;
            out.acc = acc_p + acc_visc + acc_w + phys.body.force(ri);
            out.drho_wall = drho_w;
            out.acc_wall = acc_w;
            out.max_pi = out.max_pi.max(hmax(w.max_pi.to_array()));
        }
        (out, pairs)
    }
}
