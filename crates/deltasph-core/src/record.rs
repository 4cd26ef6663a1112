//! The packed record of one particle, the layout every pass reads and every boundary writes
//! its candidates in: position, velocity, ρ − ρ0, V = m/ρ and two free slots per dimension
//! (½⟨∇ρ⟩^L in the δ form; m and p/ρ² in the standard form), 64 bytes in 2D, so a neighbour's
//! data is one cache line. A leaf module: the passes (`scheme`) and the boundaries both use it.

use crate::math::{Real, Vector};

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
