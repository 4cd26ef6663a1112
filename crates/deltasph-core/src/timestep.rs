//! The time step: the minimum of the paper's four bounds (docs/physics.md §4, under eq 5)
//! ```text
//! Δt = min{ 0.44 h/(δc0),  0.125 h²/ν,  0.25 min_i √(h/|a_i|),  CFL·min_i h/(c0 + |u_i| + h max_j|π_ij|) }
//! ```
//! Bounds whose coefficient is zero (δ = 0, ν = 0, a = 0) are omitted. The h max_j|π_ij| term
//! of the CFL bound is the viscous signal speed (Monaghan & Gingold 1983, the paper's ref. \[7\]):
//! it is applied only when μ > 0. With μ = 0 it has no physical role, and on the inviscid drop
//! it is harmful: near the free surface (p ≈ 0, slightly negative) two particles can drift to
//! a distance ~1e-11 (Wendland's ∇W → 0 as r → 0, so nothing repels them), |π_ij| ~ K|u_ji|/r
//! explodes and Δt collapsed to ~1e-12 at R/Δx = 20 (3544 steps per period instead of ~430).
//! With μ > 0 the π_ij of the bound is regularized, K|u_ji·r_ji|/(|r_ji|² + 0.01h²): on the
//! α-SPH impact (L/Δx = 50) two particles came within ~1e-13 of each other and the plain π_ij
//! drove Δt to 5e-27 at tU/L = 0.85. The viscous force itself is bounded (π_ij∇_iW_ij =
//! K(u_ji·r_ji)F_ij r_ji/|r_ji|²) and is not regularized.
//! A fixed Δt overrides all bounds.

use crate::math::Real;
use crate::scheme::{Physics, StageSummary};

/// The time-step rule of a run: the CFL number of the acoustic bound, or a fixed Δt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeStep {
    /// The CFL number of the acoustic bound.
    pub cfl: Real,
    /// A fixed Δt (no bounds applied).
    pub fixed: Option<Real>,
}

/// The four bounds at one state (∞ where a bound is absent).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// 0.44 h/(δc0): the diffusive term's bound.
    pub diffusive: Real,
    /// 0.125 h²/ν: the viscous bound.
    pub viscous: Real,
    /// 0.25 min √(h/|a|): the acceleration bound.
    pub acceleration: Real,
    /// CFL · min h/(c0 + |u| + h max|π|): the acoustic bound.
    pub cfl: Real,
}

impl Bounds {
    /// The smallest of the four: the time step.
    pub fn min(&self) -> Real {
        self.diffusive
            .min(self.viscous)
            .min(self.acceleration)
            .min(self.cfl)
    }
}

impl TimeStep {
    /// The four bounds at the state `s` summarises.
    pub fn bounds<const D: usize>(&self, phys: &Physics<D>, s: &StageSummary) -> Bounds {
        let h = phys.h();
        let inf = Real::INFINITY;
        Bounds {
            diffusive: if phys.has_diffusion() {
                0.44 * h / (phys.delta * phys.c0)
            } else {
                inf
            },
            viscous: if phys.nu() > 0.0 {
                0.125 * h * h / phys.nu()
            } else {
                inf
            },
            acceleration: if s.max_acc > 0.0 {
                0.25 * (h / s.max_acc).sqrt()
            } else {
                inf
            },
            cfl: self.cfl * s.cfl_time,
        }
    }

    /// Δt for the state summarised by `s`.
    pub fn next<const D: usize>(&self, phys: &Physics<D>, s: &StageSummary) -> Real {
        match self.fixed {
            Some(dt) => dt,
            None => self.bounds(phys, s).min(),
        }
    }
}
