//! Test cases: each module holds one case (or a family: the gravity cases) whole: its
//! configuration (the struct of its keys, their defaults and checks), its geometry and initial
//! particles, its analytic or experimental reference, its physics, its probe (`probes.csv`) and
//! its [`Case`] implementation, which is what the run driver (`run/`), the studies
//! (`reproduce/`) and the pre-flight ask of it. `io/config.rs` reads and checks a configuration
//! of any case; `registry.rs` registers the built-in cases (`case_registry!`, from which follow
//! `CaseConfig`, reading a case by its name, `with_case!` and `Case` for `CaseConfig`).

pub mod cavity;
pub mod channel;
pub mod dam_break_3d;
mod dim;
pub mod gravity;
pub mod keys_page;
pub mod oscillating_drop;
pub mod oscillating_drop_3d;
pub mod patch_impact;
pub mod patch_impact_3d;
pub mod registry;
pub mod tank;
pub mod taylor_green;
pub mod wavemaker;

pub use dim::{CaseDim, Three, Two};

use crate::io::config::Numerics;
use crate::io::config::SchemeKind;
use crate::kernel::Wendland;
use crate::math::Vector;
use crate::particles::Particles;
use crate::scheme::{BodyForce, Form, Physics, viscous_k};
use crate::sim::{SimError, Simulation};
use crate::timestep::TimeStep;

/// What the run driver, the studies and the pre-flight ask of a built-in case.
pub trait Case {
    /// The case ready to run: its simulation, duration, time unit, probe and description.
    fn prepare(&self) -> Result<AnyPrepared, SimError>;
    /// The simulated time the run ends at.
    fn t_end(&self) -> f64;
    /// Steps of a run, estimated from the CFL bound at the initial velocity scale.
    fn estimated_steps(&self) -> f64;
    /// Particles of a run, estimated from the configuration (before allocating anything).
    fn estimated_particles(&self) -> f64;
}

/// Case-specific observables written to `probes.csv`, with the numbers they add to
/// `summary.json`.
pub trait CaseProbe<const D: usize> {
    fn header(&self) -> Vec<String>;
    /// The internal state, for checkpoints.
    fn state(&self) -> Vec<f64> {
        Vec::new()
    }
    fn restore(&mut self, v: &[f64]) -> anyhow::Result<()> {
        if !v.is_empty() {
            anyhow::bail!("the checkpoint's probe state does not match the case");
        }
        Ok(())
    }
    /// The row of the current state; `p` holds the particles of all ranks in the one-process
    /// order (the simulation's own particles in one process).
    fn row(&mut self, sim: &Simulation<D>, p: &Particles<D>) -> Vec<f64>;
    /// The case's numbers in the summary (its time unit is set).
    fn summarize(&self, _s: &mut crate::summary::Summary) {}
    /// The energy the summary's ratios are taken over, where E_m0 is not a scale (a fluid at
    /// rest at t = 0, a potential with an arbitrary zero); None: E_m0.
    fn energy_scale(&self) -> Option<f64> {
        None
    }
    /// Files of the case's own written at the end of the run into its directory, (name,
    /// contents), from the last row's state (the cavity's `centerlines.csv`).
    fn files(&self) -> Vec<(&'static str, String)> {
        Vec::new()
    }
}

/// A case ready to run.
pub struct Prepared<const D: usize> {
    pub sim: Simulation<D>,
    pub t_end: f64,
    /// The time unit of the figures: the period T (drop) or L/U (impact).
    pub time_unit: f64,
    pub time_unit_name: &'static str,
    pub probe: Box<dyn CaseProbe<D>>,
    pub description: String,
}

/// A prepared case of either dimension.
pub enum AnyPrepared {
    Two(Prepared<2>),
    Three(Prepared<3>),
}

/// The physics of a case: scheme, δ, μ (α-SPH: μ = αρ0hc0/K, docs/physics.md §3) from the numerics.
pub fn physics<const D: usize>(n: &Numerics, dx: f64, c0: f64, body: BodyForce<D>) -> Physics<D> {
    let h = n.h_over_dx * dx;
    let (form, delta, mu) = match n.scheme {
        SchemeKind::Standard => (Form::Standard, 0.0, n.mu),
        SchemeKind::Delta => (Form::Delta, n.delta, n.mu),
        SchemeKind::Alpha => (
            Form::Standard,
            0.0,
            n.mu + n.alpha * n.rho0 * h * c0 / viscous_k(D),
        ),
    };
    Physics {
        form,
        kernel: Wendland::new(h),
        c0,
        rho0: n.rho0,
        delta,
        mu,
        viscous_form: n.viscous_form.unwrap_or_default(),
        p_b: 0.0,
        body,
        boundaries: Default::default(),
    }
}

/// The no-slip walls' image rule of `n` (docs/physics.md §14), where it sets one, on the walls of
/// `phys`.
pub fn no_slip_images<const D: usize>(phys: &mut Physics<D>, n: &Numerics) {
    if let Some(rule) = n.no_slip_images {
        phys.boundaries.walls.no_slip_images = rule;
    }
}

/// A simulation of `phys` and `particles` with the time step, integrator and skin of `n`, whose
/// particles must stay inside `domain` (beyond it the run has diverged).
pub fn simulation<const D: usize>(
    mut phys: Physics<D>,
    particles: crate::particles::Particles<D>,
    n: &Numerics,
    domain: (Vector<D>, Vector<D>),
) -> Result<Simulation<D>, SimError> {
    let ts = TimeStep {
        cfl: n.cfl,
        fixed: n.dt,
    };
    no_slip_images(&mut phys, n);
    Simulation::new(
        phys,
        particles,
        n.integrator,
        ts,
        n.skin_over_h,
        Some(domain),
    )
}

/// max(a, b), NaN if either is: a non-finite probe must not read as a small error.
pub(crate) fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

pub(crate) fn strings(h: &[&str]) -> Vec<String> {
    h.iter().map(|s| s.to_string()).collect()
}
