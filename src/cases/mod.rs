//! Test cases: initial particles, parameters and analytic references.

pub mod gravity;
pub mod oscillating_drop;
pub mod patch_impact;
