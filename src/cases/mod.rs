//! Test cases: initial particles, parameters and analytic references.

pub mod gravity;
pub mod oscillating_drop;
pub mod oscillating_drop_3d;
pub mod patch_impact;
pub mod patch_impact_3d;
