//! Moving mirror walls (docs/physics.md §14): Galilean invariance of a closed tank moving with
//! its fluid, and the work W_s that moving walls do in the ledger.

use crate::common::physics;
use deltasph_core::Vector;
use deltasph_core::integrate::IntegratorKind;
use deltasph_core::particles::Particles;
use deltasph_core::scheme::BodyForce;
use deltasph_core::sim::Simulation;
use deltasph_core::timestep::TimeStep;
use deltasph_core::walls::{Motion, Slip, Wall, Walls};

const DX: f64 = 1.0 / 16.0;

/// A tank [0, 1] × [0, 1] half full (depth 0.5), hydrostatic-ish, with a velocity `v` added to
/// every particle and a small slosh.
fn fluid(v: [f64; 2]) -> Particles<2> {
    let mut p = Particles::default();
    let (nx, ny) = (16, 8);
    for i in 0..nx {
        for j in 0..ny {
            let (x, y) = ((i as f64 + 0.5) * DX, (j as f64 + 0.5) * DX);
            let rho = 1.0 + (0.5 - y) / 225.0;
            let u = Vector([
                v[0] + 0.1 * (std::f64::consts::PI * x).cos(),
                v[1] + 0.05 * (std::f64::consts::PI * x).sin(),
            ]);
            p.push(Vector([x, y]), u, rho, rho * DX * DX);
        }
    }
    p
}

fn tank(v: [f64; 2], slip: Slip, integrator: IntegratorKind) -> Simulation<2> {
    let walls = vec![
        Wall::low(0, 0.0, slip),
        Wall::high(0, 1.0, slip),
        Wall::low(1, 0.0, slip),
        Wall::high(1, 1.0, slip),
    ];
    let moving = v != [0.0, 0.0];
    let motions = walls
        .iter()
        .map(|_| {
            if moving {
                Motion::Constant {
                    velocity: [v[0], v[1], 0.0],
                }
            } else {
                Motion::Rest
            }
        })
        .collect();
    let mut phys = physics(
        "delta_viscous",
        DX,
        BodyForce::Gravity {
            g: Vector([0.0, -1.0]),
        },
    );
    phys.boundaries.walls = Walls::moving(walls, motions);
    let ts = TimeStep {
        cfl: 0.5,
        fixed: Some(1e-3),
    };
    Simulation::new(phys, fluid(v), integrator, ts, 0.3, None).expect("a tank")
}

#[test]
fn a_closed_tank_moving_with_its_fluid_gives_the_runs_at_rest() {
    let v = [0.3, -0.2];
    let (vx, vy) = (v[0], v[1]);
    for (slip, integrator) in [
        (Slip::No, IntegratorKind::Rk4),
        (Slip::Free, IntegratorKind::Rk4),
        (Slip::No, IntegratorKind::Symplectic),
    ] {
        let mut a = tank([0.0, 0.0], slip, integrator);
        let mut b = tank(v, slip, integrator);
        let m: f64 = a.particles.mass.iter().sum();
        let p0 = a.particles.momentum();
        for _ in 0..150 {
            a.step(None).expect("a step");
            b.step(None).expect("a step");
        }
        let t = a.t;
        assert_eq!(t, b.t);
        let (pa, pb) = (a.gathered().into_owned(), b.gathered().into_owned());
        // (by id: the lists sort each run by its own cells)
        let mut at = vec![0; pa.len()];
        for i in 0..pa.len() {
            at[pa.id[i] as usize] = i;
        }
        for j in 0..pb.len() {
            let i = at[pb.id[j] as usize];
            for k in 0..2 {
                let dx = pb.pos[j][k] - v[k] * t - pa.pos[i][k];
                let du = pb.vel[j][k] - v[k] - pa.vel[i][k];
                assert!(
                    dx.abs() < 1e-9 && du.abs() < 1e-9,
                    "{slip:?} {integrator:?}: {dx:e} {du:e}"
                );
            }
            assert!((pb.rho[j] - pa.rho[i]).abs() < 1e-10);
        }
        let (ea, eb) = (a.ledger.energies, b.ledger.energies);
        let pm = a.particles.momentum();
        let tol = 1e-8 * ea.e_k.abs().max(1.0);
        let want_k = ea.e_k + vx * pm[0] + vy * pm[1] + 0.5 * m * (vx * vx + vy * vy);
        assert!((eb.e_k - want_k).abs() < tol, "E_k {} vs {want_k}", eb.e_k);
        // g·V = −vy
        let want_p = ea.e_p - m * (-vy) * t;
        assert!((eb.e_p - want_p).abs() < tol, "E_p {} vs {want_p}", eb.e_p);
        let (qa, qb) = (a.ledger.heats(), b.ledger.heats());
        // Q_δ, Q_ν, Q_s, Q̂_s of the relative motion, and the work of the walls
        for k in 0..4 {
            assert!(
                (qa[k] - qb[k]).abs() < tol,
                "{slip:?} {integrator:?}: heat {k}: {} vs {}",
                qa[k],
                qb[k]
            );
        }
        let want_w = vx * (pm[0] - p0[0]) + vy * (pm[1] - p0[1]) - m * (-vy) * t;
        assert_eq!(qa[4], 0.0);
        assert!(
            (qb[4] - want_w).abs() < tol,
            "{slip:?} {integrator:?}: W_s {} vs {want_w}",
            qb[4]
        );
        assert!(want_w.abs() > 1e-3, "the walls did work: {want_w}");
        // E_tot stays constant to the integrator's order: as at rest (the walls' work is
        // booked as such)
        let drift = (b.ledger.e_tot() - tank(v, slip, integrator).ledger.e_tot()).abs();
        let rest = (a.ledger.e_tot() - tank([0.0; 2], slip, integrator).ledger.e_tot()).abs();
        assert!(
            drift < 2.0 * rest + 1e-9,
            "{slip:?} {integrator:?}: E_tot drift {drift:e} (at rest {rest:e})"
        );
    }
}

#[test]
fn a_sine_motion_starts_at_rest_with_its_ramp_and_a_table_has_a_continuous_velocity() {
    let m = Motion::Sine {
        amplitude: [0.1, 0.0, 0.0],
        omega: 2.0,
        phase: 0.0,
        ramp: 3.0,
    };
    let (s, u, a) = m.at(0.0);
    assert_eq!((s[0], u[0], a[0]), (0.0, 0.0, 0.0));
    // velocity and acceleration are the derivatives of the displacement
    for t in [0.7, 2.9, 3.1, 5.0] {
        let e = 1e-5;
        let (sp, up, _) = m.at(t + e);
        let (sm, um, _) = m.at(t - e);
        let (_, u, a) = m.at(t);
        assert!(((sp[0] - sm[0]) / (2.0 * e) - u[0]).abs() < 1e-8, "t = {t}");
        assert!(((up[0] - um[0]) / (2.0 * e) - a[0]).abs() < 1e-6, "t = {t}");
    }
    let pts: Vec<(f64, f64)> = (0..20)
        .map(|k| (0.1 * k as f64, (0.3 * k as f64).sin()))
        .collect();
    let tab = Motion::Table {
        direction: [1.0, 0.0, 0.0],
        points: pts.clone().into(),
    };
    for &(t, x) in &pts {
        assert!((tab.at(t).0[0] - x).abs() < 1e-14, "through the points");
    }
    // continuous velocity across every point
    for &(t, _) in &pts[1..19] {
        let (l, r) = (tab.at(t - 1e-9).1[0], tab.at(t + 1e-9).1[0]);
        assert!((l - r).abs() < 1e-6, "t = {t}: {l} vs {r}");
    }
    // before and after the table: at rest at the ends
    assert_eq!(tab.at(-1.0).0[0], pts[0].1);
    assert_eq!(tab.at(9.0).1[0], 0.0);
}
