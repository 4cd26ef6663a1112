//! The oscillating drop of the paper's Sec. V on the core library alone: build the particles and
//! the physics, advance to t = 3 with RK4 (about one period), print the energy budget ten times.
//!
//! `cargo run --release -p deltasph-core --example drop [R/Δx]` (default 20).

use deltasph_core::Vector;
use deltasph_core::integrate::IntegratorKind;
use deltasph_core::kernel::Wendland;
use deltasph_core::particles::Particles;
use deltasph_core::scheme::{BodyForce, Form, Physics};
use deltasph_core::sim::Simulation;
use deltasph_core::timestep::TimeStep;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: i32 = match std::env::args().nth(1) {
        Some(a) => a
            .parse()
            .map_err(|_| format!("R/Δx: expected an integer, got {a}"))?,
        None => 20,
    };
    // R = A0 = B = 1, c0 = 15 A0 R (the paper's Mach number), h = 2Δx
    let (c0, dx) = (15.0, 1.0 / n as f64);
    let mut p = Particles::default();
    for i in -n..n {
        for j in -n..n {
            let (x, y) = ((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
            if x * x + y * y < 1.0 {
                // u = A0 (x, −y); the incompressible pressure (A0² + B²)(R² − r²)/2 as a density
                // of the linear equation of state p = c0²(ρ − ρ0)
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
        cfl: 2.0,
        fixed: None,
    };
    let mut sim = Simulation::new(phys, p, IntegratorKind::Rk4, dt, 0.3, None)?;
    let (e_m0, e_tot0) = (sim.ledger.energies.e_m(), sim.ledger.e_tot());
    let t_end = 3.0;
    println!("{} particles, R/Δx = {n}", sim.particles.len());
    println!("t, E_m/E_m0 - 1, Q_delta/E_m0, (E_tot - E_tot0)/E_m0");
    for k in 1..=10 {
        let t = k as f64 * t_end / 10.0;
        while sim.t < t * (1.0 - 1e-12) {
            sim.step(Some(t))?;
        }
        sim.evaluate()?;
        let l = &sim.ledger;
        println!(
            "{:.3}, {:+.4e}, {:.4e}, {:+.3e}",
            sim.t,
            l.energies.e_m() / e_m0 - 1.0,
            l.q_delta / e_m0,
            (l.e_tot() - e_tot0) / e_m0
        );
    }
    Ok(())
}
