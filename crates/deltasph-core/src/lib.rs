//! deltasph-core: the solver of deltasph, a δ-SPH code with an exact energy budget, as a
//! library (no I/O, no command line: the `deltasph` application adds the cases' files, the
//! outputs, the figures and the studies).
//!
//! It implements the standard SPH, δ-SPH and α-SPH schemes and the energy analysis of Antuono,
//! Bouscasse, Colagrossi, Marrone, "Energy conservation in the δ-SPH scheme" (CMAME 289 (2015)
//! 209–226): the Wendland kernel ([`kernel`]), particles ([`particles`]), neighbour lists
//! ([`neighbors`]), the two passes of every scheme ([`scheme`]), RK4 with frozen diffusion and
//! the symplectic scheme ([`integrate`]), the ledger of energies, powers and heats ([`energy`],
//! summed exactly: [`exact`]), the boundaries ([`boundary`]: mirror-image walls), the time step ([`timestep`]), the
//! corrections after a step ([`correction`]), the time loop ([`sim`]) and distributed runs ([`comm`], [`dist`]).
//!
//! # Example: an oscillating drop, and its energy budget
//!
//! A disc of fluid under the central force −B²r with the velocity field u = A0(x, −y) (the
//! paper's Sec. V), in δ-SPH with RK4: after some steps the mechanical energy the scheme lost
//! is found in the diffusive heat Q_δ, up to the time integration's error, a small fraction of
//! Q_δ itself. `cargo run --release -p deltasph-core --example drop` runs it to t = 3 (about a
//! period) and prints the budget.
//!
//! ```
//! use deltasph_core::integrate::IntegratorKind;
//! use deltasph_core::kernel::Wendland;
//! use deltasph_core::particles::Particles;
//! use deltasph_core::scheme::{BodyForce, Form, Physics};
//! use deltasph_core::sim::Simulation;
//! use deltasph_core::timestep::TimeStep;
//! use deltasph_core::Vector;
//!
//! /// The drop of radius 1 with R/Δx = `n` (A0 = B = 1, c0 = 15), δ-SPH, RK4 at `cfl`.
//! fn drop(n: i32, cfl: f64) -> Simulation<2> {
//!     let (c0, dx) = (15.0, 1.0 / n as f64);
//!     let mut p = Particles::default();
//!     for i in -n..n {
//!         for j in -n..n {
//!             let (x, y) = ((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
//!             if x * x + y * y < 1.0 {
//!                 // the incompressible pressure (A0² + B²)(R² − r²)/2, through p = c0²(ρ − ρ0)
//!                 let rho = 1.0 + (1.0 - x * x - y * y) / (c0 * c0);
//!                 p.push(Vector([x, y]), Vector([x, -y]), rho, dx * dx);
//!             }
//!         }
//!     }
//!     let phys = Physics {
//!         form: Form::Delta,
//!         kernel: Wendland::new(2.0 * dx),
//!         c0,
//!         rho0: 1.0,
//!         delta: 0.1,
//!         mu: 0.0,
//!         viscous_form: Default::default(),
//!         p_b: 0.0,
//!         body: BodyForce::Central { b2: 1.0 },
//!         boundaries: Default::default(),
//!     };
//!     let dt = TimeStep { cfl, fixed: None };
//!     Simulation::new(phys, p, IntegratorKind::Rk4, dt, 0.3, None).unwrap()
//! }
//!
//! /// Q_δ/E_m0 and |E_tot − E_tot0|/E_m0 at t = 0.5.
//! fn budget(cfl: f64) -> (f64, f64) {
//!     let mut sim = drop(10, cfl);
//!     let (e_m0, e_tot0) = (sim.ledger.energies.e_m(), sim.ledger.e_tot());
//!     while sim.t < 0.5 * (1.0 - 1e-12) {
//!         sim.step(Some(0.5)).unwrap();
//!     }
//!     sim.evaluate().unwrap();
//!     let l = &sim.ledger;
//!     (l.q_delta / e_m0, (l.e_tot() - e_tot0).abs() / e_m0)
//! }
//!
//! // the mechanical energy the scheme lost is the diffusive heat Q_δ, up to the time
//! // integration's error: E_tot = E_k + E_p + E_C + Q_δ closes to a few per cent of Q_δ at
//! // CFL 1 (2.8e-5 against 1.7e-3 of E_m0), and RK4 divides that error by more than 12 when
//! // Δt is halved (26 measured); a budget that does not close fails here
//! let (q1, drift1) = budget(1.0);
//! let (q2, drift2) = budget(0.5);
//! assert!(q1 > 1e-3 && (q1 - q2).abs() < 0.05 * q1, "Q_δ/E_m0 {q1:e}, {q2:e}");
//! assert!(drift1 < 0.05 * q1, "drift {drift1:e} against Q_δ {q1:e}");
//! assert!(drift2 < drift1 / 12.0, "drift {drift1:e} → {drift2:e} for Δt/2");
//! ```

#![warn(missing_docs)]

pub mod body_force;
pub mod boundary;
pub mod correction;
pub mod energy;
pub mod exact;
pub mod integrate;
pub mod kernel;
pub mod math;
pub mod neighbors;
pub mod parallel;
pub mod particles;
pub mod record;
pub mod scheme;
pub mod shifting;
pub mod sim;
pub mod simd;
pub mod timestep;

pub use math::{Real, Vector};

/// The communicator and the domain decomposition ([`parallel`]) under their short paths.
pub use parallel::{comm, dist};

/// The mirror-image walls ([`boundary::mirror`]) under their earlier path.
pub use boundary::mirror as walls;
