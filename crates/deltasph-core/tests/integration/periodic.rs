//! Periodic axes (docs/physics.md §13): the copies across the seams make a periodic flow's
//! result independent of where the seam is, keep a uniform flow exactly uniform, close the
//! ledger with a body force along a periodic axis (E_p of the unwrapped positions), and give
//! the same bits for any thread count and after a resume from any state.

use crate::common::physics;
use deltasph_core::Vector;
use deltasph_core::boundary::periodic::Periodic;
use deltasph_core::integrate::IntegratorKind;
use deltasph_core::particles::Particles;
use deltasph_core::scheme::BodyForce;
use deltasph_core::sim::Simulation;
use deltasph_core::timestep::TimeStep;
use deltasph_core::walls::{Slip, Wall, Walls};

const N: usize = 16;
const DX: f64 = 1.0 / N as f64;

/// A lattice filling [0, 1)², shifted by `offset` (mod 1), with a smooth periodic velocity and
/// density perturbation of amplitude `amp` (0: at rest, uniform).
fn lattice(offset: [f64; 2], u0: [f64; 2], amp: f64) -> Particles<2> {
    let mut p = Particles::default();
    let tau = std::f64::consts::TAU;
    for i in 0..N {
        for j in 0..N {
            // the flow is a function of the unshifted position: the shifted run is the same
            // flow, translated
            let (x, y) = ((i as f64 + 0.5) * DX, (j as f64 + 0.5) * DX);
            let u = Vector([
                u0[0] + amp * (tau * y).sin() * (1.0 + 0.3 * (tau * x).cos()),
                u0[1] + amp * (tau * x).cos(),
            ]);
            let rho = 1.0 + 0.2 * amp * (tau * (x + 2.0 * y)).sin();
            let at = Vector([
                (x + offset[0]).rem_euclid(1.0),
                (y + offset[1]).rem_euclid(1.0),
            ]);
            p.push(at, u, rho, rho * DX * DX);
        }
    }
    p
}

fn sim(
    p: Particles<2>,
    axes: [bool; 2],
    scheme: &str,
    body: BodyForce<2>,
    walls: Option<Walls>,
) -> Simulation<2> {
    let mut phys = physics(scheme, DX, body);
    phys.boundaries.periodic =
        Periodic::new(axes, Vector([0.0, 0.0]), Vector([1.0, 1.0])).expect("a periodic box");
    if let Some(w) = walls {
        phys.boundaries.walls = w;
    }
    let ts = TimeStep {
        cfl: 0.5,
        fixed: Some(1e-3),
    };
    Simulation::new(phys, p, IntegratorKind::Rk4, ts, 0.3, None).expect("a simulation")
}

/// The energy row (E_k, E_p, E_C, heats) after `steps` steps.
fn energy_after(s: &mut Simulation<2>, steps: usize) -> Vec<f64> {
    for _ in 0..steps {
        s.step(None).expect("a step");
    }
    s.evaluate().expect("an evaluation");
    let e = s.ledger.energies;
    let mut v = vec![e.e_k, e.e_p, e.e_c];
    v.extend(s.ledger.heats());
    v
}

#[test]
fn a_uniform_flow_in_a_doubly_periodic_box_stays_uniform_and_moves_by_u_t() {
    let u0 = [0.7, -0.4];
    let p0 = lattice([0.0, 0.0], u0, 0.0);
    let mut s = sim(
        p0.clone(),
        [true, true],
        "delta_viscous",
        BodyForce::None,
        None,
    );
    let e0 = s.ledger.energies;
    let steps = 100;
    for _ in 0..steps {
        s.step(None).expect("a step");
    }
    let t = s.t;
    let p = s.gathered();
    assert_eq!(p.len(), p0.len(), "the copies are not particles of the run");
    let periodic = s.phys.boundaries.periodic;
    for i in 0..p.len() {
        let id = p.id[i] as usize;
        assert_eq!(p.rho[i], 1.0, "ρ stays ρ0 exactly");
        assert_eq!(p.vel[i].0, u0, "u stays uniform exactly");
        // (every list build wraps: the unwrapped position is x0 + u t)
        let x = periodic.unwrapped(p.pos[i], &p.wrap[i]);
        for k in 0..2 {
            let want = p0.pos[id][k] + u0[k] * t;
            assert!(
                (x[k] - want).abs() < 1e-12,
                "particle {id}: {x:?} vs x0 + u t"
            );
            assert!(p.pos[i][k] >= -0.5 && p.pos[i][k] < 1.5);
        }
    }
    // (the particles crossed the seams several times)
    assert!(p.wrap.iter().any(|n| n[0].abs() >= 1));
    let e = s.ledger.energies;
    assert_eq!(e.e_k, e0.e_k);
    assert_eq!(e.e_c, e0.e_c);
    assert!(s.ledger.heats().iter().all(|&q| q == 0.0));
}

#[test]
fn translating_a_periodic_flow_across_the_seams_changes_no_energy_row() {
    for scheme in ["delta_viscous", "standard"] {
        let mut a = sim(
            lattice([0.0, 0.0], [0.3, 0.1], 0.2),
            [true, true],
            scheme,
            BodyForce::None,
            None,
        );
        let mut b = sim(
            lattice([0.37, 0.61], [0.3, 0.1], 0.2),
            [true, true],
            scheme,
            BodyForce::None,
            None,
        );
        let (ea, eb) = (energy_after(&mut a, 100), energy_after(&mut b, 100));
        let scale = ea[0].abs().max(1e-30);
        for (k, (x, y)) in ea.iter().zip(&eb).enumerate() {
            assert!(
                (x - y).abs() <= 1e-9 * scale,
                "{scheme}: entry {k}: {x:e} vs {y:e} (seams moved by (0.37, 0.61))"
            );
        }
        // the flow did something: the heats are not zero
        if scheme == "delta_viscous" {
            assert!(ea[3] > 1e-6 * scale && ea[4] > 1e-6 * scale, "{ea:?}");
        }
    }
}

/// A channel: periodic in x, no-slip walls at y = 0 and y = 1, a body force along x.
fn channel(offset: f64) -> Simulation<2> {
    let walls = Walls::new(vec![
        Wall::low(1, 0.0, Slip::No),
        Wall::high(1, 1.0, Slip::No),
    ]);
    sim(
        lattice([offset, 0.0], [0.5, 0.0], 0.1),
        [true, false],
        "delta_viscous",
        BodyForce::Gravity {
            g: Vector([2.0, 0.0]),
        },
        Some(walls),
    )
}

#[test]
fn a_channel_with_a_body_force_along_the_periodic_axis_closes_its_ledger() {
    let mut a = channel(0.0);
    let (start, ep_a) = (a.ledger.e_tot(), a.ledger.energies.e_p);
    let ea = energy_after(&mut a, 300);
    // E_p of the unwrapped positions keeps falling as the flow runs down the channel
    let p = a.gathered();
    assert!(
        p.wrap.iter().any(|n| n[0] != 0),
        "particles crossed the seam"
    );
    assert!(ea[1] - ep_a < -0.05, "E_p fell: {}", ea[1] - ep_a);
    // (RK4's error: 2.6e-6, 6.2e-8, 8.0e-10 at Δt = 2e-3, 1e-3, 5e-4 over t = 0.3)
    let drift = (a.ledger.e_tot() - start).abs();
    assert!(
        drift < 1e-7 * ea[1].abs(),
        "E_tot drift {drift:e} (E_p {})",
        ea[1]
    );
    // and the seam's place does not matter, walls and their images of the copies included
    // (E_p relative to the start: the potential's zero moves with the seam)
    let mut b = channel(0.43);
    let ep_b = b.ledger.energies.e_p;
    let mut eb = energy_after(&mut b, 300);
    eb[1] -= ep_b;
    let mut ea = ea;
    ea[1] -= ep_a;
    for (k, (x, y)) in ea.iter().zip(&eb).enumerate() {
        assert!(
            (x - y).abs() <= 1e-9 * ea[0].abs(),
            "entry {k}: {x:e} vs {y:e}"
        );
    }
}

#[test]
fn a_periodic_run_gives_the_same_bits_for_any_thread_count_and_after_a_resume() {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool")
            .install(|| {
                let mut s = channel(0.2);
                energy_after(&mut s, 40);
                (s.gathered().into_owned(), s.ledger)
            })
    };
    let (p1, l1) = run(1);
    let (p3, l3) = run(3);
    assert_eq!(p1, p3);
    assert_eq!(l1.energies, l3.energies);
    assert_eq!(l1.heats(), l3.heats());

    // a resume from a state in the middle of a list's life continues bit for bit
    let mut a = channel(0.2);
    for _ in 0..23 {
        a.step(None).expect("a step");
    }
    let lp = a.list_positions();
    let lp: Vec<Vector<2>> = (0..lp.len()).map(|i| lp.get(i)).collect();
    let saved = (a.gathered().into_owned(), lp);
    let (t, step, dt, heats, stats) = (a.t, a.step, a.last_dt, a.ledger.heats(), a.stats);
    let mut b = channel(0.2);
    b.restore(saved.0, t, step, dt, heats, stats, Some(&saved.1))
        .expect("a restore");
    for _ in 0..17 {
        a.step(None).expect("a step");
        b.step(None).expect("a step");
    }
    assert_eq!(a.gathered().into_owned(), b.gathered().into_owned());
    assert_eq!(a.ledger.heats(), b.ledger.heats());
}

#[test]
fn a_wall_across_a_periodic_axis_and_a_short_period_are_refused() {
    let mut phys = physics("delta", DX, BodyForce::None);
    phys.boundaries.periodic =
        Periodic::new([true, false], Vector([0.0, 0.0]), Vector([1.0, 1.0])).unwrap();
    phys.boundaries.walls = Walls::new(vec![Wall::low(0, 0.0, Slip::Free)]);
    let ts = TimeStep {
        cfl: 0.5,
        fixed: None,
    };
    let p = lattice([0.0, 0.0], [0.0, 0.0], 0.0);
    let e = Simulation::new(phys.clone(), p.clone(), IntegratorKind::Rk4, ts, 0.3, None)
        .err()
        .expect("refused");
    assert!(
        e.to_string()
            .contains("perpendicular to the periodic axis x"),
        "{e}"
    );
    phys.boundaries.walls = Walls::default();
    phys.boundaries.periodic =
        Periodic::new([true, false], Vector([0.0, 0.0]), Vector([0.3, 1.0])).unwrap();
    let e = Simulation::new(phys, p, IntegratorKind::Rk4, ts, 0.3, None)
        .err()
        .expect("refused");
    assert!(e.to_string().contains("shorter than twice"), "{e}");
    assert!(Periodic::<2>::new([true, false], Vector([1.0, 0.0]), Vector([1.0, 1.0])).is_err());
}
