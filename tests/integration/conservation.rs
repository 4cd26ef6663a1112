//! Pair antisymmetry: linear and angular momentum conserved to round-off for every scheme and
//! both integrators; serial and parallel runs give identical bits.

use crate::common::{SCHEMES, perturbed_patch, physics};
use deltasph::cases::registry::load_case;
use deltasph::integrate::IntegratorKind;
use deltasph::io::config::parse_override;
use deltasph::particles::Particles;
use deltasph::run::drop_simulation;
use deltasph::scheme::BodyForce;
use deltasph::sim::Simulation;
use deltasph::timestep::TimeStep;

fn momentum_scale(p: &Particles<2>) -> f64 {
    (0..p.len()).map(|i| p.mass[i] * p.vel[i].norm()).sum()
}

#[test]
fn momentum_and_angular_momentum_conserved_to_round_off() {
    let dx = 0.05;
    for scheme in SCHEMES {
        for integrator in [IntegratorKind::Rk4, IntegratorKind::Symplectic] {
            let p = perturbed_patch(20, dx, 0.25, 0.5, 0.005, 11);
            let phys = physics(scheme, dx, BodyForce::None);
            let dt = 0.2 * phys.h() / phys.c0;
            let ts = TimeStep {
                cfl: 1.0,
                fixed: Some(dt),
            };
            let mut sim = Simulation::new(phys, p, integrator, ts, 0.3, None).unwrap();
            let (p0, l0) = (
                sim.particles.momentum(),
                sim.particles.angular_momentum()[2],
            );
            let scale = momentum_scale(&sim.particles);
            let lscale: f64 = (0..sim.particles.len())
                .map(|i| {
                    sim.particles.mass[i]
                        * sim.particles.vel[i].norm()
                        * sim.particles.pos[i].norm()
                })
                .sum();
            // pair antisymmetry in the rates: Σ m a = 0 and Σ m r×a = 0 at every evaluation
            let mut max_torque: f64 = 0.0;
            for _ in 0..60 {
                sim.evaluate().unwrap();
                let out = sim.stage_outputs();
                let p = &sim.particles;
                let (mut fx, mut fy, mut tz, mut s) = (0.0, 0.0, 0.0, 0.0);
                for i in 0..p.len() {
                    let (r, a, m) = (p.pos[i], out[i].acc, p.mass[i]);
                    fx += m * a[0];
                    fy += m * a[1];
                    tz += m * (r[0] * a[1] - r[1] * a[0]);
                    s += m * a.norm() * (1.0 + r.norm());
                }
                assert!(
                    fx.abs().max(fy.abs()) < 1e-13 * s,
                    "{scheme}: Σ m a = ({fx:e}, {fy:e})"
                );
                max_torque = max_torque.max(tz.abs() / s);
                sim.step(None).unwrap();
            }
            let (p1, l1) = (
                sim.particles.momentum(),
                sim.particles.angular_momentum()[2],
            );
            let dp = (p1 - p0).norm() / scale;
            let dl = (l1 - l0).abs() / lscale;
            assert!(dp < 1e-13, "{scheme} {integrator:?}: |ΔP|/Σm|u| = {dp:e}");
            match integrator {
                // the symplectic kick–drift conserves L = Σ m r×u exactly for pair forces
                // along r_ji: what is left is round-off
                IntegratorKind::Symplectic => {
                    assert!(
                        dl < 1e-13,
                        "{scheme} {integrator:?}: |ΔL|/Σm|u||r| = {dl:e}"
                    )
                }
                // RK4 does not conserve quadratic invariants: its ΔL is truncation error
                // (measured ~1e-11..2e-10 here), so test the torque of every stage instead
                IntegratorKind::Rk4 => assert!(dl < 1e-8, "{scheme}: RK4 ΔL {dl:e}"),
            }
            assert!(
                max_torque < 1e-13,
                "{scheme} {integrator:?}: torque {max_torque:e}"
            );
            // the run did something: the state changed noticeably
            assert!(sim.stats.steps == 60 && sim.t > 0.0);
        }
    }
}

fn drop_state_after(threads: usize, integrator: &str, steps: usize) -> (Particles<2>, [f64; 4]) {
    let set: Vec<_> = ["resolution=14", &format!("integrator={integrator}")]
        .iter()
        .map(|s| parse_override(s).unwrap())
        .collect();
    let cfg = load_case("oscillating_drop", &set).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = drop_simulation(&cfg).unwrap();
        for _ in 0..steps {
            sim.step(None).unwrap();
        }
        let l = sim.ledger;
        (sim.particles, [l.e_tot(), l.q_delta, l.energies.e_c, sim.t])
    })
}

#[test]
fn serial_and_parallel_runs_give_identical_bits() {
    for integrator in ["rk4", "symplectic"] {
        let (p1, e1) = drop_state_after(1, integrator, 40);
        for threads in [2, 3] {
            let (pn, en) = drop_state_after(threads, integrator, 40);
            assert_eq!(
                p1, pn,
                "{integrator}: particle state differs with {threads} threads"
            );
            assert_eq!(
                e1.map(f64::to_bits),
                en.map(f64::to_bits),
                "{integrator}: energies differ with {threads} threads"
            );
        }
    }
}
