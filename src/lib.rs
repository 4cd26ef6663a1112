//! deltasph: a δ-SPH solver with an exact energy budget.
//!
//! Implements the standard SPH, δ-SPH and α-SPH schemes and the energy analysis of
//! Antuono, Bouscasse, Colagrossi, Marrone, "Energy conservation in the δ-SPH scheme"
//! (extended in CMAME 289 (2015) 209–226). See README.md for the architecture.

pub mod bench;
pub mod cases;
pub mod cli;
pub mod comm;
pub mod dist;
pub mod energy;
pub mod exact;
pub mod integrate;
pub mod io;
pub mod kernel;
pub mod math;
pub mod neighbors;
pub mod particles;
pub mod plot;
pub mod reproduce;
pub mod run;
pub mod scheme;
pub mod sim;
pub mod simd;
pub mod timestep;
pub mod validate;
pub mod walls;

pub use math::{Real, Vector};
