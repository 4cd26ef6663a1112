//! The dimension of the paper's cases: the drop and the impact are one configuration type each,
//! generic over [`CaseDim`] ([`Two`]: the paper's, [`Three`]: our extension), which gives each
//! dimension its case name, keys, description and default resolution.

use super::oscillating_drop::{DROP_KEYS, DROP3D_KEYS};
use super::patch_impact::{IMPACT_KEYS, IMPACT3D_KEYS};

/// The dimension of a paper case: its name, keys and default resolution in 2D and 3D (the
/// drop and the impact have the same keys in both, the 3D impact adds the width W).
pub trait CaseDim:
    Clone + Copy + std::fmt::Debug + PartialEq + Default + Send + Sync + 'static
{
    const D: usize;
    const DROP_NAME: &'static str;
    const DROP_KEYS: &'static [(&'static str, &'static str)];
    const IMPACT_NAME: &'static str;
    const IMPACT_KEYS: &'static [(&'static str, &'static str)];
    /// What the drop and the impact of this dimension are (`deltasph cases`).
    const DROP_DESCRIPTION: &'static str;
    const IMPACT_DESCRIPTION: &'static str;
    /// The default resolution (R/Δx, L/Δx): 50 in 2D (the paper's lowest), 20 in 3D (34k
    /// drop particles, 16k impact particles: minutes on a laptop).
    const RESOLUTION: u32;
    /// The largest resolution accepted.
    const MAX_RESOLUTION: f64;
}

/// The plane (the paper's cases).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Two;

/// Space (our extension of the paper's cases).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Three;

impl CaseDim for Two {
    const D: usize = 2;
    const DROP_NAME: &'static str = "oscillating_drop";
    const DROP_DESCRIPTION: &'static str = "2D drop under a central force -B²r oscillating as an ellipse (paper Sec. V), analytic a(t)";
    const IMPACT_DESCRIPTION: &'static str =
        "2D impact of two fluid patches at ±U (paper Sec. VI), analytic incompressible energy loss";
    const DROP_KEYS: &'static [(&'static str, &'static str)] = DROP_KEYS;
    const IMPACT_NAME: &'static str = "patch_impact";
    const IMPACT_KEYS: &'static [(&'static str, &'static str)] = IMPACT_KEYS;
    const RESOLUTION: u32 = 50;
    const MAX_RESOLUTION: f64 = 4000.0;
}

impl CaseDim for Three {
    const D: usize = 3;
    const DROP_NAME: &'static str = "oscillating_drop_3d";
    const DROP_DESCRIPTION: &'static str = "3D drop under a central force -B²r oscillating as an ellipsoid (our extension), analytic semi-axes";
    const IMPACT_DESCRIPTION: &'static str =
        "3D impact of two fluid boxes at ±U (our extension), analytic incompressible energy loss";
    const DROP_KEYS: &'static [(&'static str, &'static str)] = DROP3D_KEYS;
    const IMPACT_NAME: &'static str = "patch_impact_3d";
    const IMPACT_KEYS: &'static [(&'static str, &'static str)] = IMPACT3D_KEYS;
    const RESOLUTION: u32 = 20;
    const MAX_RESOLUTION: f64 = 400.0;
}
