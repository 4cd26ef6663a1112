//! The energy budget of docs/physics.md §5 (the paper's eq 7–18).
//!
//! ```text
//! E_k = Σ m|u|²/2,  E_p = −Σ m φ,  E_C = Σ m c0² [ln(ρ/ρ0) + ρ0/ρ − 1],  E_m = E_k + E_p
//! d/dt (E_k + E_p + E_C) = P_δ + P_ν + P_s + P̂_s                             (eq 15)
//! Q_x = −∫ P_x dt,  E_tot = E_k + E_p + E_C + Q_δ + Q_ν + Q_s + Q̂_s = const   (eq 11, 18)
//! ```
//! Moving walls (docs/physics.md §14) do the work W_s = ∫Ẇ_s dt on the fluid, Ẇ_s = Σ_W F_W·u_W:
//! then Q_s = −∫(P_s − Ẇ_s) dt and E_tot = E_k + E_p + E_C + Q_δ + Q_ν + Q_s + Q̂_s − W_s (the
//! entry W_s is a work, [`LedgerEntry::work`]; zero, and left out of the outputs, while every
//! wall is at rest).
//! The entries (P_x, Q_x) are declared once ([`LEDGER`]); the outputs iterate them.
//! The powers are summed by the stage pass from the same arrays as the rates
//! ([`crate::scheme::StageOut`], [`crate::scheme::Physics::add_powers`]; the energies:
//! [`crate::scheme::Physics::energies`]); the heats are integrated by the time integrator with its own
//! stage weights ([`Heat`]), so E_tot − E_tot0 measures the time-integration error only.

use crate::comm::Scope;
use crate::exact::ExactSum;
use crate::math::Real;

/// One entry of the energy budget: a power P_x of d(E_k + E_p + E_C)/dt (eq 15) and its heat
/// Q_x = −∫P_x dt (eq 11), with the names the outputs give them. [`LEDGER`] lists them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LedgerEntry {
    /// The power's column in energy.csv (`P_delta`).
    pub power: &'static str,
    /// The heat's column in energy.csv (`Q_delta`); summary.json reports it over E_m0 as
    /// `q_delta_over_e_m0` ([`LedgerEntry::summary_key`]).
    pub heat: &'static str,
    /// The heat as the figures write it (`Q_δ`).
    pub symbol: &'static str,
    /// A work done on the fluid (W_s = ∫Ẇ_s dt, its "power" Ẇ_s) rather than a heat: it enters
    /// E_tot with a minus sign and is taken out of Q_s (docs/physics.md §14); the outputs show
    /// it only for a run whose walls move.
    pub work: bool,
    /// Booked by a correction after the step ([`crate::correction`]), not summed by the stage
    /// pass: the outputs show it only for a run that registers a correction booking into it
    /// (particle shifting's Q_shift, docs/physics.md §16).
    pub correction: bool,
}

impl LedgerEntry {
    /// The heat over E_m0 in summary.json: the heat's column in lower case, `_over_e_m0`.
    pub fn summary_key(&self) -> String {
        format!("{}_over_e_m0", self.heat.to_lowercase())
    }
}

/// Declares the budget's entries once: the fields of [`Powers`] and [`EnergyLedger`], their
/// arrays in this order and the names of [`LEDGER`]. energy.csv's heat and power columns, the
/// closure E_tot, the checkpoints' heats, summary.json and the energy figure iterate [`LEDGER`]
/// (docs/architecture.md, "add a ledger entry").
macro_rules! ledger_entries {
    ($( $(#[$doc:meta])* $p:ident, $q:ident: $pcol:literal, $qcol:literal, $sym:literal, $work:literal, $corr:literal; )*) => {
        /// The entries of the energy budget, in the order of the outputs.
        pub const LEDGER: &[LedgerEntry] = &[
            $( LedgerEntry { power: $pcol, heat: $qcol, symbol: $sym, work: $work, correction: $corr }, )*
        ];

        /// Powers of the budget at one state (eq 15–17, 9, 13); the boundary powers are zero
        /// without boundaries. One field per entry of [`LEDGER`].
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct Powers {
            $( $(#[$doc])* pub $p: Real, )*
        }

        impl Powers {
            /// The powers in the order of [`LEDGER`].
            pub fn values(&self) -> [Real; ENTRIES] {
                [$(self.$p),*]
            }

            /// The powers from their values in the order of [`LEDGER`].
            pub fn from_values(v: [Real; ENTRIES]) -> Powers {
                let [$($p),*] = v;
                Powers { $($p),* }
            }
        }

        /// The running budget: heats integrated in time and the energies of the current state.
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct EnergyLedger {
            $(
                #[doc = concat!("`", $qcol, "` (J), the integral in time of [`Powers::", stringify!($p),
                    "`] by the integrator's weights: a heat Q_x = −∫P_x dt (with moving walls ",
                    "Q_s = −∫(P_s − Ẇ_s) dt), or the work W_s = ∫Ẇ_s dt (docs/physics.md §5, §14).")]
                pub $q: Real,
            )*
            /// Energies of the current state.
            pub energies: Energies,
            /// Powers at the current state (the last evaluation at it).
            pub powers: Powers,
        }

        impl EnergyLedger {
            /// The heats in the order of [`LEDGER`].
            pub fn heats(&self) -> [Real; ENTRIES] {
                [$(self.$q),*]
            }

            /// Set the heats from their values in the order of [`LEDGER`] (a checkpoint's).
            pub fn set_heats(&mut self, v: [Real; ENTRIES]) {
                let [$($q),*] = v;
                $( self.$q = $q; )*
            }
        }
    };
}

/// The number of entries of the budget.
pub const ENTRIES: usize = 6;
const _: () = assert!(LEDGER.len() == ENTRIES);

/// The entries the stage pass sums ([`PowerSums`]): the first ones of [`LEDGER`]; those after
/// them are booked by corrections only.
pub const STAGE_ENTRIES: usize = 5;
const _: () = assert!(LEDGER[STAGE_ENTRIES - 1].work && LEDGER[STAGE_ENTRIES].correction);

/// The index of Q_s in [`LEDGER`] (the heat a moving wall's work is taken out of).
const Q_S: usize = 2;
const _: () = assert!(LEDGER[Q_S].power.len() == 3 && !LEDGER[Q_S].work);

ledger_entries! {
    /// P_δ = Σ (p_i/ρ_i) δhc0 𝒟_i V_i, the diffusive term's power (eq 16).
    p_delta, q_delta: "P_delta", "Q_delta", "Q_δ", false, false;
    /// P_ν = Σ m_i u_i·a_i^ν, the viscous power (eq 17).
    p_nu, q_nu: "P_nu", "Q_nu", "Q_ν", false, false;
    /// P_s = Σ m_i u_i·a_i^W, the boundaries' power through the momentum equation (eq 9).
    p_s, q_s: "P_s", "Q_s", "Q_s", false, false;
    /// P̂_s = Σ m_i (p_i/ρ_i²)(dρ_i/dt)^W, through the continuity equation (eq 13).
    p_s_hat, q_s_hat: "P_s_hat", "Q_s_hat", "Q̂_s", false, false;
    /// Ẇ_s = Σ_W F_W·u_W, the power moving walls put into the fluid (docs/physics.md §14);
    /// its entry is the work W_s = ∫Ẇ_s dt.
    wdot_s, w_s: "Wdot_s", "W_s", "W_s", true, false;
    /// P_shift: what particle shifting changes of E_k + E_p + E_C per unit time, over its last
    /// step (docs/physics.md §16: the δ⁺ shift moves E_p only, so Q_shift = −ΔE_p summed over
    /// the shifts); booked by the correction, not by the stage pass.
    p_shift, q_shift: "P_shift", "Q_shift", "Q_shift", false, true;
}

impl Powers {
    /// s·self, component-wise.
    pub fn scaled(self, s: Real) -> Powers {
        let v = self.values();
        Powers::from_values(std::array::from_fn(|k| s * v[k]))
    }

    /// self + o, component-wise.
    pub fn plus(self, o: Powers) -> Powers {
        let (a, b) = (self.values(), o.values());
        Powers::from_values(std::array::from_fn(|k| a[k] + b[k]))
    }

    /// The block sums in order.
    pub fn fold(parts: &[Powers]) -> Powers {
        parts.iter().fold(Powers::default(), |a, &b| a.plus(b))
    }
}

/// The stage pass's powers (the first [`STAGE_ENTRIES`] of [`LEDGER`]) summed exactly
/// ([`ExactSum`]): the same bits for any order of the particles, so for any thread count,
/// partition and rank count.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PowerSums(pub [ExactSum; STAGE_ENTRIES]);

impl PowerSums {
    /// Add the sums of block `o` (exact: the result does not depend on the order of the blocks).
    pub fn merge(&mut self, o: &PowerSums) {
        for (a, b) in self.0.iter_mut().zip(o.0.iter()) {
            a.merge(b);
        }
    }

    /// The sums of blocks (in any order).
    pub fn merged<'a>(parts: impl IntoIterator<Item = &'a PowerSums>) -> PowerSums {
        let mut t = PowerSums::default();
        for p in parts {
            t.merge(p);
        }
        t
    }

    /// The global powers: these sums combined over the ranks of `scope`, rounded (the
    /// corrections' entries zero).
    pub fn powers(mut self, scope: Scope<'_>) -> Powers {
        scope.comm.sum_exact(&mut self.0);
        Powers::from_values(std::array::from_fn(|k| {
            self.0.get(k).map_or(0.0, |s| s.value())
        }))
    }
}

/// Heat increments of one time step: Q_x += −∫ P_x dt by the integrator's quadrature.
pub type Heat = Powers;

/// The state energies.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// E_k = Σ m_i|u_i|²/2, the kinetic energy (J; per unit depth in 2D).
    pub e_k: Real,
    /// E_p = −Σ m_i φ_i, the potential energy of the body force (J; along a periodic axis at the
    /// unwrapped positions, docs/physics.md §13).
    pub e_p: Real,
    /// E_C = Σ m_i c0²[ln(ρ_i/ρ0) + ρ0/ρ_i − 1] (+ the background pressure's p_b(1/ρ0 − 1/ρ_i)
    /// per unit mass, docs/physics.md §13), the compressible energy (J; eq 14, zero at ρ = ρ0).
    pub e_c: Real,
}

impl Energies {
    /// E_m = E_k + E_p, the mechanical energy (J).
    pub fn e_m(&self) -> Real {
        self.e_k + self.e_p
    }
}

/// Compressible energy of one particle per unit mass: c0²[ln(ρ/ρ0) + ρ0/ρ − 1] (eq 14 with the
/// constant −1 so that it vanishes at ρ = ρ0), written as c0²[ln(1+x) − x/(1+x)], x = ρ/ρ0 − 1,
/// to avoid the cancellation of O(1) terms near ρ0.
#[inline]
pub fn compressible_energy_density(c0: Real, rho0: Real, rho: Real) -> Real {
    let x = (rho - rho0) / rho0;
    c0 * c0 * (x.ln_1p() - x / (1.0 + x))
}

impl EnergyLedger {
    /// Add one step's heat increments.
    /// A work entry's increment is −∫Ẇ dt (the integrators integrate every power the same
    /// way): W_s gains ∫Ẇ dt and Q_s = −∫(P_s − Ẇ_s) dt (docs/physics.md §14).
    pub fn advance(&mut self, heat: Heat) {
        let (mut q, h) = (self.heats(), heat.values());
        for k in 0..ENTRIES {
            if LEDGER[k].work {
                if h[k] != 0.0 {
                    q[k] -= h[k];
                    q[Q_S] -= h[k];
                }
            } else {
                q[k] += h[k];
            }
        }
        self.set_heats(q);
    }

    /// E_tot = E_k + E_p + E_C + Σ Q_x − W_s over the entries of [`LEDGER`] (eq 18, §14),
    /// summed in that order.
    pub fn e_tot(&self) -> Real {
        let e = &self.energies;
        self.heats()
            .iter()
            .zip(LEDGER)
            .fold(
                e.e_k + e.e_p + e.e_c,
                |s, (q, l)| if l.work { s - q } else { s + q },
            )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compressible_energy_matches_eq14() {
        let (c0, rho0): (f64, f64) = (15.0, 1.0);
        for rho in [0.6, 0.97, 1.0, 1.003, 1.4] {
            let direct = c0 * c0 * ((rho / rho0).ln() + rho0 / rho - 1.0);
            let e = compressible_energy_density(c0, rho0, rho);
            assert!((e - direct).abs() < 1e-12 * c0 * c0, "rho={rho}");
            assert!(e >= 0.0);
        }
        assert_eq!(compressible_energy_density(c0, rho0, rho0), 0.0);
        // dE_C/dρ = p/ρ² = c0²(ρ−ρ0)/ρ²
        let rho = 1.01;
        let fd = (compressible_energy_density(c0, rho0, rho + 1e-6)
            - compressible_energy_density(c0, rho0, rho - 1e-6))
            / 2e-6;
        assert!((fd - c0 * c0 * (rho - rho0) / (rho * rho)).abs() < 1e-6);
    }
}
