//! The energy budget of docs/physics.md §5 (the paper's eq 7–18).
//!
//! ```text
//! E_k = Σ m|u|²/2,  E_p = −Σ m φ,  E_C = Σ m c0² [ln(ρ/ρ0) + ρ0/ρ − 1],  E_m = E_k + E_p
//! d/dt (E_k + E_p + E_C) = P_δ + P_ν + P_s + P̂_s                             (eq 15)
//! Q_x = −∫ P_x dt,  E_tot = E_k + E_p + E_C + Q_δ + Q_ν + Q_s + Q̂_s = const   (eq 11, 18)
//! ```
//! The powers are summed by the stage pass from the same arrays as the rates
//! ([`crate::scheme::StageOut`]); the heats are integrated by the time integrator with its own
//! stage weights ([`Heat`]), so E_tot − E_tot0 measures the time-integration error only.

use crate::comm::Scope;
use crate::exact::ExactSum;
use crate::math::Real;
use crate::particles::Particles;
use crate::scheme::Physics;
use rayon::prelude::*;

/// Powers of the budget at one state (eq 15–17, 9, 13); the wall powers are zero without walls.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Powers {
    pub p_delta: Real,
    pub p_nu: Real,
    pub p_s: Real,
    pub p_s_hat: Real,
}

impl Powers {
    /// s·self, component-wise.
    pub fn scaled(self, s: Real) -> Powers {
        Powers {
            p_delta: s * self.p_delta,
            p_nu: s * self.p_nu,
            p_s: s * self.p_s,
            p_s_hat: s * self.p_s_hat,
        }
    }

    /// self + o, component-wise.
    pub fn plus(self, o: Powers) -> Powers {
        Powers {
            p_delta: self.p_delta + o.p_delta,
            p_nu: self.p_nu + o.p_nu,
            p_s: self.p_s + o.p_s,
            p_s_hat: self.p_s_hat + o.p_s_hat,
        }
    }

    /// The block sums in order.
    pub fn fold(parts: &[Powers]) -> Powers {
        parts.iter().fold(Powers::default(), |a, &b| a.plus(b))
    }
}

/// The four powers summed exactly ([`ExactSum`]): the same bits for any order of the particles,
/// so for any thread count, partition and rank count.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PowerSums(pub [ExactSum; 4]);

impl PowerSums {
    /// Add particle i's shares of the four powers (from its stage output).
    #[inline]
    pub fn add_particle<const D: usize>(
        &mut self,
        phys: &Physics<D>,
        mass: Real,
        rho: Real,
        vel: crate::math::Vector<D>,
        o: &crate::scheme::StageOut<D>,
    ) {
        let [d, nu, s, sh] = &mut self.0;
        d.add(phys.power_delta(mass, rho, o));
        nu.add(phys.power_nu(mass, vel, o));
        let (ps, psh) = phys.power_wall(mass, rho, vel, o);
        s.add(ps);
        sh.add(psh);
    }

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

    /// The global powers: these sums combined over the ranks of `scope`, rounded.
    pub fn powers(mut self, scope: Scope<'_>) -> Powers {
        scope.comm.sum_exact(&mut self.0);
        let [d, nu, s, sh] = &self.0;
        Powers {
            p_delta: d.value(),
            p_nu: nu.value(),
            p_s: s.value(),
            p_s_hat: sh.value(),
        }
    }
}

/// Heat increments of one time step: Q_x += −∫ P_x dt by the integrator's quadrature.
pub type Heat = Powers;

/// The state energies.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    pub e_k: Real,
    pub e_p: Real,
    pub e_c: Real,
}

impl Energies {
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

/// E_k, E_p, E_C of a particle set, summed exactly ([`ExactSum`]): the same bits for any order
/// of the particles and any thread count.
pub fn measure<const D: usize>(phys: &Physics<D>, p: &Particles<D>) -> Energies {
    measure_in(phys, p, Scope::alone(p.len()))
}

/// [`measure`] over the owned particles of `scope`, combined over its ranks.
pub fn measure_in<const D: usize>(
    phys: &Physics<D>,
    p: &Particles<D>,
    scope: Scope<'_>,
) -> Energies {
    const BLOCK: usize = 2048;
    let n = scope.owned.min(p.len());
    let parts: Vec<[ExactSum; 3]> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut e: [ExactSum; 3] = Default::default();
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                let m = p.mass[i];
                e[0].add(0.5 * m * p.vel[i].norm2());
                e[1].add(-(m * phys.body.potential(p.pos[i])));
                e[2].add(m * compressible_energy_density(phys.c0, phys.rho0, p.rho[i]));
            }
            e
        })
        .collect();
    let mut t: [ExactSum; 3] = Default::default();
    for b in &parts {
        for k in 0..3 {
            t[k].merge(&b[k]);
        }
    }
    scope.comm.sum_exact(&mut t);
    Energies {
        e_k: t[0].value(),
        e_p: t[1].value(),
        e_c: t[2].value(),
    }
}

/// The running budget: heats integrated in time and the energies of the current state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyLedger {
    pub q_delta: Real,
    pub q_nu: Real,
    pub q_s: Real,
    pub q_s_hat: Real,
    /// Energies of the current state.
    pub energies: Energies,
    /// Powers at the current state (the last evaluation at it).
    pub powers: Powers,
}

impl EnergyLedger {
    /// Add one step's heat increments.
    pub fn advance(&mut self, heat: Heat) {
        self.q_delta += heat.p_delta;
        self.q_nu += heat.p_nu;
        self.q_s += heat.p_s;
        self.q_s_hat += heat.p_s_hat;
    }

    pub fn e_tot(&self) -> Real {
        let e = &self.energies;
        e.e_k + e.e_p + e.e_c + self.q_delta + self.q_nu + self.q_s + self.q_s_hat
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
