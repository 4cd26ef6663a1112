//! deltasph: a δ-SPH solver with an exact energy budget.
//!
//! Implements the standard SPH, δ-SPH and α-SPH schemes and the energy analysis of
//! Antuono, Bouscasse, Colagrossi, Marrone, "Energy conservation in the δ-SPH scheme"
//! (extended in CMAME 289 (2015) 209–226). The solver is the `deltasph-core` library (re-exported
//! here module by module); this crate is the application around it: the cases, their files and
//! outputs, the figures, the studies, the benchmarks and the command line (docs/architecture.md).

pub use deltasph_core::{
    Real, Vector, boundary, comm, dist, energy, exact, integrate, kernel, math, neighbors,
    particles, scheme, shifting, sim, simd, timestep, walls,
};

pub mod alloc;
pub mod bench;
pub mod cases;
pub mod cli;
pub mod gallery;
pub mod io;
pub mod plot;
pub mod reproduce;
pub mod run;
pub mod summary;
pub mod validate;
