//! Corrections: changes of the state after a step that are not part of the equations of motion,
//! the place of particle shifting (docs/physics.md §15). A correction is one implementation of
//! [`Correction`]; [`crate::sim::Simulation::add_correction`] registers it, and the time loop
//! applies the registered corrections in order after every step, after the boundaries' safety
//! nets and before the state checks.
//!
//! A correction books the energy it changes: it returns the heat increments, per entry of the
//! ledger ([`crate::energy::LEDGER`]), that balance the change of E_k + E_p + E_C it made, so
//! E_tot = E_k + E_p + E_C + Σ Q_x is what it was before the correction (a shifting scheme books
//! into its own entry, Q_shift). The time loop adds them to the ledger ([`Heat`]).

use crate::comm::Scope;
use crate::energy::Heat;
use crate::integrate::Neighbors;
use crate::math::Real;
use crate::particles::Particles;
use crate::scheme::Physics;

/// What a correction sees after a step.
pub struct Context<'a, 'n, const D: usize> {
    /// The run's physics.
    pub phys: &'a Physics<D>,
    /// The state after the step: the owned particles are the first `owned`; the rest (the
    /// halo of a distributed run) hold the values of the step's start, so a correction that
    /// reads its neighbours' state syncs the fields it reads first (`scope.sync_each`).
    pub particles: &'a mut Particles<D>,
    /// The number of owned particles, the first of `particles`.
    pub owned: usize,
    /// The reductions (exact sums over the owned particles of every rank) and the halo.
    pub scope: Scope<'a>,
    /// The neighbour list of the run: [`Neighbors::ensure`] makes it cover the current
    /// positions before it is used.
    pub nb: &'a mut Neighbors<'n, D>,
    /// The time at the end of the step (s).
    pub t: Real,
    /// The step's Δt (s).
    pub dt: Real,
}

/// One kind of correction (see the module doc).
pub trait Correction<const D: usize>: Send + Sync {
    /// Its name in messages.
    fn name(&self) -> &str;

    /// The heat columns of the ledger's correction entries it books into
    /// ([`crate::energy::LedgerEntry::correction`]; `Q_shift`): the outputs show them only
    /// in a run that registers it.
    fn books(&self) -> &'static [&'static str] {
        &[]
    }

    /// Change the owned particles of `cx` and return the heat increments (per ledger entry)
    /// that balance the change of E_k + E_p + E_C it made; summed over the ranks, the same on
    /// every rank, and the same bits for any thread count. An error stops the run (the message
    /// says why).
    fn apply(&self, cx: &mut Context<'_, '_, D>) -> Result<Heat, String>;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::energy::Powers;
    use crate::exact::ExactSum;
    use crate::integrate::IntegratorKind;
    use crate::kernel::Wendland;
    use crate::math::Vector;
    use crate::scheme::{BodyForce, Form};
    use crate::sim::Simulation;
    use crate::timestep::TimeStep;

    /// A test correction: every owned velocity scaled by 1 − ε (a damping), its loss of E_k
    /// booked as viscous heat.
    struct Damping(Real);

    impl Correction<2> for Damping {
        fn name(&self) -> &str {
            "damping"
        }
        fn apply(&self, cx: &mut Context<'_, '_, 2>) -> Result<Heat, String> {
            let p = &mut *cx.particles;
            let mut de = [ExactSum::default()];
            for i in 0..cx.owned {
                let before = 0.5 * p.mass[i] * p.vel[i].norm2();
                p.vel[i] = p.vel[i] * (1.0 - self.0);
                de[0].add(0.5 * p.mass[i] * p.vel[i].norm2() - before);
            }
            cx.scope.comm.sum_exact(&mut de);
            Ok(Powers {
                p_nu: -de[0].value(),
                ..Default::default()
            })
        }
    }

    /// The drop of the crate's example at R/Δx = 10 (δ-SPH, RK4).
    fn drop() -> Simulation<2> {
        let (n, c0) = (10, 15.0);
        let dx = 1.0 / n as f64;
        let mut p = Particles::default();
        for i in -n..n {
            for j in -n..n {
                let (x, y) = ((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
                if x * x + y * y < 1.0 {
                    let rho = 1.0 + (1.0 - x * x - y * y) / (c0 * c0);
                    p.push(Vector([x, y]), Vector([x, -y]), rho, dx * dx);
                }
            }
        }
        let phys = Physics {
            form: Form::Delta,
            kernel: Wendland::new(2.0 * dx),
            c0,
            rho0: 1.0,
            delta: 0.1,
            mu: 0.0,
            viscous_form: Default::default(),
            p_b: 0.0,
            body: BodyForce::Central { b2: 1.0 },
            boundaries: Default::default(),
        };
        let dt = TimeStep {
            cfl: 0.5,
            fixed: None,
        };
        Simulation::new(phys, p, IntegratorKind::Rk4, dt, 0.3, None).unwrap()
    }

    /// (E_tot − E_tot0)/E_m0, Q_ν/E_m0 and E_k/E_m0 after 40 steps.
    fn budget(sim: &mut Simulation<2>) -> (Real, Real, Real) {
        let (e_m0, e_tot0) = (sim.ledger.energies.e_m(), sim.ledger.e_tot());
        for _ in 0..40 {
            sim.step(None).unwrap();
        }
        let l = &sim.ledger;
        (
            (l.e_tot() - e_tot0) / e_m0,
            l.q_nu / e_m0,
            l.energies.e_k / e_m0,
        )
    }

    #[test]
    fn a_correction_changes_the_state_and_the_budget_still_closes() {
        let mut plain = drop();
        let (drift0, q0, ek0) = budget(&mut plain);
        let mut damped = drop();
        damped.add_correction(Box::new(Damping(1e-3)));
        let (drift, q, ek) = budget(&mut damped);
        assert_eq!(q0, 0.0, "no viscosity in the plain run");
        // 40 steps at 1e-3 remove ~8% of E_k, booked as Q_ν …
        assert!(ek < 0.95 * ek0, "E_k/E_m0 {ek} vs {ek0}");
        assert!(q > 0.02, "Q_ν/E_m0 {q:e}");
        // … so E_tot moves only by the integration error, as in the plain run (without the
        // entry it would fall by Q_ν)
        assert!(drift.abs() < 1e-3 * q, "drift {drift:e}, Q_ν {q:e}");
        assert!(
            drift.abs() < 10.0 * drift0.abs() + 1e-9,
            "{drift:e} vs {drift0:e}"
        );
    }
}
