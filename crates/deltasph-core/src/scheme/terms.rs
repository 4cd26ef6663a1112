//! The terms of the equations, each written once as the scalar function of one pair (or one
//! particle) with its citation (the paper's equation, docs/physics.md §3); the reference pass
//! (`reference.rs`) sums them, for the fluid neighbours and the wall images alike: the
//! independent statement that the solver's block form (`passes.rs`, the same terms over lanes of
//! four neighbours) is tested against to round-off (crates/deltasph-core/tests/integration/simd.rs); the equation of state is
//! [`super::Physics::pressure`], the body force
//! `body_force.rs`, the wall images `boundary/mirror.rs` and `boundary/tail.rs`.
//!
//! Notation of a pair: r_ji = x_j − x_i, u_ji = u_j − u_i, ∇_iW_ij = F_ij r_ji, V_j = m_j/ρ_j.

use crate::math::{Real, Vector};

/// eq 1, continuity (standard SPH): the pair's share of Σ_j m_j u_ji·∇_iW_ij (`ugw` =
/// u_ji·∇_iW_ij); dρ_i/dt = −Σ.
#[inline(always)]
pub fn continuity_standard(mj: Real, ugw: Real) -> Real {
    mj * ugw
}

/// eq 3, continuity (δ-SPH): the pair's share of Σ_j u_ji·∇_iW_ij V_j; dρ_i/dt = −ρ_i Σ + δhc0𝒟_i.
#[inline(always)]
pub fn continuity_delta(ugw: Real, vj: Real) -> Real {
    ugw * vj
}

/// eq 1, momentum (standard SPH): the pair's share of Σ_j m_j (p_j/ρ_j² + p_i/ρ_i²) ∇_iW_ij
/// (`pi_rho2` = p_i/ρ_i²); du_i/dt = −Σ + ….
#[inline(always)]
pub fn momentum_standard<const D: usize>(
    gw: Vector<D>,
    mj: Real,
    pj: Real,
    rhoj: Real,
    pi_rho2: Real,
) -> Vector<D> {
    gw * (mj * (pj / (rhoj * rhoj) + pi_rho2))
}

/// eq 3, momentum (δ-SPH): the pair's share of Σ_j (p_j + p_i) ∇_iW_ij V_j; du_i/dt = −Σ/ρ_i + ….
#[inline(always)]
pub fn momentum_delta<const D: usize>(gw: Vector<D>, pj: Real, pi: Real, vj: Real) -> Vector<D> {
    gw * ((pj + pi) * vj)
}

/// eq 2, viscosity: π_ij = K u_ji·r_ji/|r_ji|² (`ur` = u_ji·r_ji, `r2` = |r_ji|², K = 2(n + 2)),
/// the pair's share of Σ_j π_ij ∇_iW_ij V_j; du_i/dt += (μ/ρ_i) Σ.
#[inline(always)]
pub fn viscous<const D: usize>(gw: Vector<D>, k: Real, ur: Real, r2: Real, vj: Real) -> Vector<D> {
    gw * (k * ur / r2 * vj)
}

/// Morris et al. (1997), docs/physics.md §15: the pair's share of Σ_j F_ij u_ji V_j
/// (`uji` = u_j − u_i); du_i/dt += 2ν Σ = 2(μ/ρ0) Σ.
#[inline(always)]
pub fn viscous_morris<const D: usize>(f: Real, uji: Vector<D>, vj: Real) -> Vector<D> {
    uji * (2.0 * f * vj)
}

/// |π_ij| regularized with η² = 0.01h² for the time-step bound (Monaghan's choice): π_ij itself
/// grows like K|u_ji|/r when two particles nearly coincide, while the viscous force π_ij∇W stays
/// bounded (∇W = F r_ji).
#[inline(always)]
pub fn viscous_bound(k: Real, ur: Real, r2: Real, eta2: Real) -> Real {
    k * ur.abs() / (r2 + eta2)
}

/// eq 5: ψ_ji = (ρ_j − ρ_i) − ½(⟨∇ρ⟩^L_i + ⟨∇ρ⟩^L_j)·r_ji, the density difference corrected by
/// the renormalized gradients.
#[inline(always)]
pub fn psi<const D: usize>(
    rhoj: Real,
    rhoi: Real,
    gi: Vector<D>,
    gj: Vector<D>,
    rji: Vector<D>,
) -> Real {
    (rhoj - rhoi) - 0.5 * (gi + gj).dot(rji)
}

/// eq 4: the pair's share of Σ_j ψ_ji F_ij V_j; 𝒟_i = 2 Σ.
#[inline(always)]
pub fn diffusion(psi: Real, f: Real, vj: Real) -> Real {
    psi * f * vj
}
