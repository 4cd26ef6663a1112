//! The application's integration tests, as one test binary: each file of this directory is a
//! module (one build and one link for all of them, instead of one per file). The tests of the
//! solver alone are the core's, in `crates/deltasph-core/tests/integration/`.
//!
//! Tiers: everything here is the fast tier, run by `cargo test --profile test-release`. A long
//! validation run (tens of seconds or more) belongs to the slow tier: mark it
//! `#[ignore = "slow tier: …"]`, and `cargo test --profile test-release --tests -- --ignored`
//! runs it (`.ci/run` runs both tiers).

mod common;

mod channel;
mod cli;
mod conservation;
mod dam_break_3d;
mod distributed;
mod docs;
mod drop;
mod energy_budget;
mod gravity;
mod impact;
mod refusals;
mod reliability;
mod restart;
mod rundir;
mod shutdown;
mod solids;
mod three_d;
mod vortices;
mod vtk;
