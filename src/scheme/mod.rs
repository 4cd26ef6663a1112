//! The SPH right-hand sides: standard SPH (eq 1), δ-SPH (eq 3–5), α-SPH and physical viscosity
//! (eq 2), with the per-particle power terms of the energy budget (eq 15–17) computed in the same
//! neighbour sweep and from the same numbers as the rates.
//!
//! Two passes, both gather loops over a [`NeighborList`] (each particle writes only its own
//! output, so the result is bit-identical for any thread count):
//! - [`Physics::renormalized_gradient`] (δ-SPH only): L_i and ⟨∇ρ⟩^L_i.
//! - [`Physics::stage`]: continuity, momentum, body force, viscosity, 𝒟_i (computed or frozen),
//!   P_δ and P_ν per particle, and the pair quantities the time-step bounds need.
//!
//! The terms are chosen at compile time (const generic flags dispatched once per pass), so a run
//! with δ = 0 or μ = 0 pays nothing for them.

pub mod body_force;

pub use body_force::BodyForce;

use crate::kernel::Wendland;
use crate::math::{Matrix, Real, Vector};
use crate::neighbors::NeighborList;
use rayon::prelude::*;

/// Which discretisation of the continuity and momentum equations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// eq 1: dρ_i/dt = −Σ m_j u_ji·∇_iW_ij, du_i/dt = −Σ m_j (p_j/ρ_j² + p_i/ρ_i²)∇_iW_ij + …
    Standard,
    /// eq 3: dρ_i/dt = −ρ_i Σ u_ji·∇_iW_ij V_j + δhc0𝒟_i, du_i/dt = −(1/ρ_i)Σ(p_j+p_i)∇_iW_ij V_j + …
    Delta,
}

/// Smallest eigenvalue of L_i⁻¹ (≈ 1 in the bulk, ≈ 0.5 on a flat free surface) below which the
/// renormalization is considered degenerate (isolated particles, filaments, splash corners) and
/// L_i = I is used instead, i.e. the plain SPH gradient (PHYSICS.md §3 and §7).
pub const RENORMALIZATION_GUARD: Real = 0.1;

/// Viscous kernel constant K = 2(n+2) of eq 2.
pub const fn viscous_k(d: usize) -> Real {
    2.0 * (d as Real + 2.0)
}

/// Physical model of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Physics<const D: usize> {
    pub form: Form,
    pub kernel: Wendland<D>,
    pub c0: Real,
    pub rho0: Real,
    /// δ of the diffusive term (only used with [`Form::Delta`]; 0 switches it off).
    pub delta: Real,
    /// Dynamic viscosity μ of eq 2 (physical plus the α-SPH μ = αρ0hc0/K).
    pub mu: Real,
    pub body: BodyForce<D>,
}

/// Read-only view of the evolved state at one stage.
#[derive(Clone, Copy)]
pub struct State<'a, const D: usize> {
    pub pos: &'a [Vector<D>],
    pub vel: &'a [Vector<D>],
    pub rho: &'a [Real],
    pub mass: &'a [Real],
}

/// What the stage pass writes for one particle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageOut<const D: usize> {
    /// dρ_i/dt.
    pub drho: Real,
    /// du_i/dt (all terms).
    pub acc: Vector<D>,
    /// The viscous part of du_i/dt.
    pub acc_visc: Vector<D>,
    /// 𝒟_i (eq 4) used in this stage (computed or frozen; 0 without diffusion).
    pub diffusion: Real,
    /// This particle's share of P_δ: (p_i/ρ_i) δhc0 𝒟_i V_i (eq 16).
    pub p_delta: Real,
    /// This particle's share of P_ν: m_i u_i·a_i^visc.
    pub p_nu: Real,
    /// max_j |π_ij| (eq 2, regularized by η² = 0.01h²) for the CFL bound; 0 when μ = 0.
    pub max_pi: Real,
    /// Number of neighbours inside the kernel support.
    pub pairs: u32,
}

/// How the diffusive term 𝒟_i enters a stage.
#[derive(Clone, Copy)]
pub enum Diffusion<'a, const D: usize> {
    /// No diffusive term (standard SPH, δ = 0).
    Off,
    /// Compute 𝒟_i from the renormalized gradients ⟨∇ρ⟩^L of this state.
    Compute(&'a [Vector<D>]),
    /// Use the 𝒟_i frozen at the start of the step (RK4 with frozen diffusion).
    Frozen(&'a [Real]),
}

/// Global reductions of one stage pass (serial sums in particle order: deterministic).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageSummary {
    pub p_delta: Real,
    pub p_nu: Real,
    /// Force power Σ m_i u_i·f_i (= −dE_p/dt for a conservative force).
    pub p_body: Real,
    pub max_acc: Real,
    /// min_i h/(c0 + |u_i| + h max_j|π_ij|), the CFL bound without the CFL factor (the π_ij
    /// term only when μ > 0).
    pub cfl_time: Real,
    pub pairs: u64,
}

const DIFF_OFF: u8 = 0;
const DIFF_COMPUTE: u8 = 1;
const DIFF_FROZEN: u8 = 2;

impl<const D: usize> Physics<D> {
    /// Linear equation of state p = c0²(ρ − ρ0) (eq 1).
    #[inline(always)]
    pub fn pressure(&self, rho: Real) -> Real {
        self.c0 * self.c0 * (rho - self.rho0)
    }

    pub fn h(&self) -> Real {
        self.kernel.h()
    }

    /// True if the diffusive term is active.
    pub fn has_diffusion(&self) -> bool {
        self.form == Form::Delta && self.delta > 0.0
    }

    /// Kinematic viscosity ν = μ/ρ0 (for the time-step bound).
    pub fn nu(&self) -> Real {
        self.mu / self.rho0
    }

    /// Pass A of δ-SPH (eq 5): the renormalized density gradient
    /// ⟨∇ρ⟩^L_i = L_i Σ_j (ρ_j − ρ_i) ∇_iW_ij V_j,  L_i = [Σ_j r_ji ⊗ ∇_iW_ij V_j]⁻¹,
    /// with L_i = I where L_i⁻¹ is degenerate ([`RENORMALIZATION_GUARD`]).
    /// Returns the number of pairs inside the support.
    pub fn renormalized_gradient(
        &self,
        nb: &NeighborList<D>,
        st: State<'_, D>,
        out: &mut [Vector<D>],
    ) -> u64 {
        let s2 = self.kernel.support().powi(2);
        let pairs: u64 = out
            .par_iter_mut()
            .enumerate()
            .map(|(i, g)| {
                let (ri, rhoi) = (st.pos[i], st.rho[i]);
                let mut linv = Matrix::<D>::ZERO;
                let mut raw = Vector::<D>::ZERO;
                let mut n = 0u64;
                for &j in nb.of(i) {
                    let j = j as usize;
                    let rji = st.pos[j] - ri;
                    let r2 = rji.norm2();
                    if r2 >= s2 {
                        continue;
                    }
                    n += 1;
                    let fv = self.kernel.f(r2.sqrt()) * st.mass[j] / st.rho[j];
                    linv.add_scaled(&rji.outer(rji), fv);
                    raw += rji * ((st.rho[j] - rhoi) * fv);
                }
                *g = if linv.min_eigenvalue_sym() < RENORMALIZATION_GUARD {
                    raw
                } else {
                    match linv.inverse() {
                        Some(l) => l.mul_vec(raw),
                        None => raw,
                    }
                };
                n
            })
            .sum();
        pairs
    }

    /// Pass B: the rates of one stage and the per-particle powers.
    pub fn stage(
        &self,
        nb: &NeighborList<D>,
        st: State<'_, D>,
        diffusion: Diffusion<'_, D>,
        out: &mut [StageOut<D>],
    ) {
        let visc = self.mu > 0.0;
        let diffusion = if self.has_diffusion() {
            diffusion
        } else {
            Diffusion::Off
        };
        macro_rules! go {
            ($form:expr, $diff:expr, $visc:expr, $g:expr, $d:expr) => {
                out.par_iter_mut().enumerate().for_each(|(i, o)| {
                    *o = self.particle::<{ $form }, { $diff }, { $visc }>(i, nb, st, $g, $d)
                })
            };
        }
        let empty_g: &[Vector<D>] = &[];
        let empty_d: &[Real] = &[];
        let delta_form = self.form == Form::Delta;
        match (delta_form, diffusion, visc) {
            (false, _, false) => go!(false, DIFF_OFF, false, empty_g, empty_d),
            (false, _, true) => go!(false, DIFF_OFF, true, empty_g, empty_d),
            (true, Diffusion::Off, false) => go!(true, DIFF_OFF, false, empty_g, empty_d),
            (true, Diffusion::Off, true) => go!(true, DIFF_OFF, true, empty_g, empty_d),
            (true, Diffusion::Compute(g), false) => go!(true, DIFF_COMPUTE, false, g, empty_d),
            (true, Diffusion::Compute(g), true) => go!(true, DIFF_COMPUTE, true, g, empty_d),
            (true, Diffusion::Frozen(d), false) => go!(true, DIFF_FROZEN, false, empty_g, d),
            (true, Diffusion::Frozen(d), true) => go!(true, DIFF_FROZEN, true, empty_g, d),
        }
    }

    /// One particle of the stage pass. Every term cites PHYSICS.md §3 / the paper's equations.
    #[inline(always)]
    fn particle<const DELTA_FORM: bool, const DIFF: u8, const VISC: bool>(
        &self,
        i: usize,
        nb: &NeighborList<D>,
        st: State<'_, D>,
        grad: &[Vector<D>],
        frozen: &[Real],
    ) -> StageOut<D> {
        let s2 = self.kernel.support().powi(2);
        let k_visc = viscous_k(D);
        let eta2 = 0.01 * self.kernel.h() * self.kernel.h();
        let (ri, ui, rhoi, mi) = (st.pos[i], st.vel[i], st.rho[i], st.mass[i]);
        let pi = self.pressure(rhoi);
        let pi_rho2 = pi / (rhoi * rhoi);
        let gi = if DIFF == DIFF_COMPUTE {
            grad[i]
        } else {
            Vector::ZERO
        };
        let mut div = 0.0; // δ form: Σ u_ji·∇W V_j; standard: Σ m_j u_ji·∇W
        let mut ap = Vector::<D>::ZERO; // pressure sum
        let mut av = Vector::<D>::ZERO; // Σ π_ij ∇_iW_ij V_j
        let mut dsum = 0.0; // Σ ψ_ji F_ij V_j
        let mut max_pi: Real = 0.0;
        let mut pairs = 0u32;
        for &j in nb.of(i) {
            let j = j as usize;
            let rji = st.pos[j] - ri;
            let r2 = rji.norm2();
            if r2 >= s2 {
                continue;
            }
            pairs += 1;
            let f = self.kernel.f(r2.sqrt());
            let gw = rji * f; // ∇_iW_ij = F_ij r_ji (§1)
            let uji = st.vel[j] - ui;
            let (rhoj, mj) = (st.rho[j], st.mass[j]);
            let vj = mj / rhoj;
            let pj = self.pressure(rhoj);
            let ugw = uji.dot(gw);
            if DELTA_FORM {
                div += ugw * vj; // eq 3, continuity
                ap += gw * ((pj + pi) * vj); // eq 3, momentum
            } else {
                div += mj * ugw; // eq 1, continuity
                ap += gw * (mj * (pj / (rhoj * rhoj) + pi_rho2)); // eq 1, momentum
            }
            if VISC {
                // π_ij = K u_ji·r_ji/|r_ji|² (eq 2)
                let ur = uji.dot(rji);
                av += gw * (k_visc * ur / r2 * vj);
                // for the time-step bound, π_ij regularized with η² = 0.01h² (Monaghan's
                // choice): π_ij itself grows like K|u_ji|/r when two particles nearly coincide,
                // while the viscous force π_ij∇W stays bounded (∇W = F r_ji)
                max_pi = max_pi.max(k_visc * ur.abs() / (r2 + eta2));
            }
            if DIFF == DIFF_COMPUTE {
                // ψ_ji = (ρ_j − ρ_i) − ½(⟨∇ρ⟩^L_i + ⟨∇ρ⟩^L_j)·r_ji (eq 5)
                let psi = (rhoj - rhoi) - 0.5 * (gi + grad[j]).dot(rji);
                dsum += psi * f * vj;
            }
        }
        // 𝒟_i = 2 Σ_j ψ_ji F_ij V_j (eq 4, Σ over j)
        let d_i = match DIFF {
            DIFF_COMPUTE => 2.0 * dsum,
            DIFF_FROZEN => frozen[i],
            _ => 0.0,
        };
        let dhc = self.delta * self.kernel.h() * self.c0;
        let acc_visc = if VISC {
            av * (self.mu / rhoi) // (μ/ρ_i) Σ π_ij ∇_iW_ij V_j (eq 1 and 3)
        } else {
            Vector::ZERO
        };
        let (drho, acc_p) = if DELTA_FORM {
            (-rhoi * div + dhc * d_i, ap * (-1.0 / rhoi))
        } else {
            (-div, -ap)
        };
        let acc = acc_p + acc_visc + self.body.force(ri);
        StageOut {
            drho,
            acc,
            acc_visc,
            diffusion: d_i,
            // (p_i/ρ_i) δhc0 𝒟_i V_i = m_i (p_i/ρ_i²) δhc0 𝒟_i (eq 16)
            p_delta: if DIFF != DIFF_OFF {
                mi * pi_rho2 * dhc * d_i
            } else {
                0.0
            },
            p_nu: if VISC { mi * ui.dot(acc_visc) } else { 0.0 },
            max_pi,
            pairs,
        }
    }

    /// Serial reductions of a stage pass (fixed order: the same bits for any thread count).
    pub fn summarize(&self, st: State<'_, D>, out: &[StageOut<D>]) -> StageSummary {
        let h = self.kernel.h();
        let mut s = StageSummary {
            cfl_time: Real::INFINITY,
            ..Default::default()
        };
        for (i, o) in out.iter().enumerate() {
            s.p_delta += o.p_delta;
            s.p_nu += o.p_nu;
            s.p_body += st.mass[i] * st.vel[i].dot(self.body.force(st.pos[i]));
            s.max_acc = s.max_acc.max(o.acc.norm());
            // the π_ij term is the viscous signal speed: absent when μ = 0 (see timestep.rs)
            let visc = if self.mu > 0.0 { h * o.max_pi } else { 0.0 };
            s.cfl_time = s.cfl_time.min(h / (self.c0 + st.vel[i].norm() + visc));
            s.pairs += o.pairs as u64;
        }
        s
    }
}
