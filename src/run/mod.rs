//! Running a configured case end to end: build the simulation, advance it, write
//! `energy.csv`, `probes.csv` and (last, atomically) `summary.json`.

use crate::cases::gravity::{
    self as grav, GravityCase, GravityGeometry, MARTIN_MOYCE, hydrostatic_pressure,
    standing_wave_omega,
};
use crate::cases::oscillating_drop::{DropGeometry, DropOde, semi_axes};
use crate::cases::oscillating_drop_3d::{Drop3dGeometry, Drop3dOde, semi_axes_3d};
use crate::cases::patch_impact::{ImpactGeometry, energy_loss_ratio};
use crate::cases::patch_impact_3d::{Impact3dGeometry, energy_loss_ratio_3d};
use crate::comm::Comm;
use crate::io::checkpoint::Checkpoint;
use crate::io::config::{
    CaseConfig, Drop3dConfig, DropConfig, GravityConfig, GravityKind, Impact3dConfig, ImpactConfig,
    Numerics, SchemeKind,
};
use crate::io::{CsvWriter, write_atomic};
use crate::kernel::Wendland;
use crate::math::Vector;
use crate::particles::Particles;
use crate::scheme::{BodyForce, Form, Physics, viscous_k};
use crate::sim::{SimError, Simulation};
use crate::timestep::TimeStep;
use anyhow::Context;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

mod observers;
pub use observers::write_particles;
use observers::{LoopErr, Observer, RunLog};

/// The header of `energy.csv` (DESIGN.md output contract).
pub const ENERGY_HEADER: &[&str] = &[
    "t", "step", "dt", "E_k", "E_p", "E_c", "E_m", "Q_delta", "Q_nu", "Q_s", "Q_s_hat", "E_tot",
    "P_delta", "P_nu", "P_s", "P_s_hat",
];

/// |E_tot − E_tot0|/E_m0 above which a completed run is reported `suspect`: the budget of a
/// sound run closes to time-integration level (1e-8 to 1e-3 in every case we test; the impact at
/// CFL 0.5 ~1e-3), while the failures it flags lose or gain percents (CFL = 10: 5.2; standard SPH
/// over 12 periods: 0.44; the wall impact at CFL 2: 0.04).
pub const SUSPECT_DRIFT: f64 = 1e-2;

/// Why a completed run's result should not be trusted, if it should not.
fn suspect_reason(s: &Summary) -> Option<String> {
    let mut figures = vec![
        ("e_tot_drift_over_e_m0", Some(s.e_tot_drift_over_e_m0)),
        ("q_delta_over_e_m0", Some(s.q_delta_over_e_m0)),
        ("e_c_change_over_e_m0", Some(s.e_c_change_over_e_m0)),
        ("q_s_over_e_m0", Some(s.q_s_over_e_m0)),
        ("q_s_hat_over_e_m0", Some(s.q_s_hat_over_e_m0)),
        ("e_m0", Some(s.e_m0)),
        ("a_error_max", s.a_error_max),
        ("e_m_final_over_e_m0", s.e_m_final_over_e_m0),
    ];
    figures.retain(|(_, v)| v.is_some_and(|v| !v.is_finite()));
    if let Some((name, _)) = figures.first() {
        return Some(format!(
            "completed, but `{name}` is not finite: the result is not trustworthy"
        ));
    }
    let d = s.e_tot_drift_over_e_m0;
    if d.abs() > SUSPECT_DRIFT {
        return Some(format!(
            "completed, but the energy budget does not close: (E_tot − E_tot0)/E_m0 = {d:.3e} \
             (a sound run stays below {SUSPECT_DRIFT:e}); the time step is too large for this \
             case (try a smaller cfl) or the scheme is unstable here"
        ));
    }
    None
}

/// The header of the drop's `probes.csv`.
pub const DROP_PROBE_HEADER: &[&str] =
    &["t", "a", "b", "a_exact", "b_exact", "a_extent", "b_extent"];

/// The header of the impact's `probes.csv`.
pub const IMPACT_PROBE_HEADER: &[&str] = &["t", "E_m", "E_m_exact"];

pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("DELTASPH_GIT"), ")");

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
        body,
        walls: crate::walls::Walls::default(),
    }
}

/// A simulation of `phys` and `particles` with the time step, integrator and skin of `n`, whose
/// particles must stay inside `domain` (beyond it the run has diverged).
pub fn simulation<const D: usize>(
    phys: Physics<D>,
    particles: crate::particles::Particles<D>,
    n: &Numerics,
    domain: (Vector<D>, Vector<D>),
) -> Result<Simulation<D>, SimError> {
    let ts = TimeStep {
        cfl: n.cfl,
        fixed: n.dt,
    };
    Simulation::new(
        phys,
        particles,
        n.integrator,
        ts,
        n.skin_over_h,
        Some(domain),
    )
}

/// The physics of a drop configuration.
pub fn drop_physics(cfg: &DropConfig) -> Physics<2> {
    physics(
        &cfg.numerics(),
        cfg.r / cfg.resolution as f64,
        cfg.c0(),
        BodyForce::Central { b2: cfg.b * cfg.b },
    )
}

pub fn drop_geometry(cfg: &DropConfig) -> DropGeometry {
    DropGeometry {
        r: cfg.r,
        b: cfg.b,
        a0: cfg.a0,
        rho0: cfg.numerics.rho0,
        c0: cfg.c0(),
        resolution: cfg.resolution,
    }
}

/// The drop's period T (from the analytic ODE) and the run's end time.
pub fn drop_times(cfg: &DropConfig) -> (f64, f64) {
    period_and_end(cfg, DropOde::period(cfg.r, cfg.b, cfg.a0))
}

/// The period and the end time of a drop (`t_end`, or `periods` periods, 12 by default).
fn period_and_end<K: crate::io::config::CaseDim>(cfg: &DropConfig<K>, period: f64) -> (f64, f64) {
    let t_end = match (cfg.t_end, cfg.periods) {
        (Some(t), _) => t,
        (None, Some(p)) => p * period,
        (None, None) => 12.0 * period,
    };
    (period, t_end)
}

/// A ready-to-run drop simulation.
pub fn drop_simulation(cfg: &DropConfig) -> Result<Simulation<2>, SimError> {
    let phys = drop_physics(cfg);
    let geo = drop_geometry(cfg);
    let domain = geo.domain_bound(phys.h());
    simulation(phys, geo.particles(), &cfg.numerics(), domain)
}

/// One rank of a distributed drop run (collective; see [`Simulation::into_rank`]).
pub fn drop_simulation_distributed(
    cfg: &DropConfig,
    comm: Arc<dyn Comm>,
    partition: crate::dist::Partition,
) -> Result<Simulation<2>, SimError> {
    drop_simulation(cfg)?.into_rank(comm, partition)
}

pub fn impact_geometry(cfg: &ImpactConfig) -> ImpactGeometry {
    ImpactGeometry {
        l: cfg.l,
        h: cfg.h,
        u: cfg.u,
        rho0: cfg.numerics.rho0,
        resolution: cfg.resolution,
        wall: cfg.wall,
    }
}

/// The physics of an impact configuration (no body force, c0 = U/mach; the wall of the
/// one-patch variant).
pub fn impact_physics(cfg: &ImpactConfig) -> Physics<2> {
    let mut phys = physics(
        &cfg.numerics(),
        cfg.l / cfg.resolution as f64,
        cfg.c0(),
        BodyForce::None,
    );
    phys.walls = impact_geometry(cfg).walls();
    phys
}

/// The physics of a gravity case: gravity (0, −g), its walls.
pub fn gravity_physics<K: GravityKind>(cfg: &GravityConfig<K>) -> Physics<2> {
    let geo = cfg.geometry();
    let mut phys = physics(
        &cfg.numerics(),
        geo.dx,
        cfg.c0(),
        BodyForce::Gravity {
            g: Vector([0.0, -cfg.g]),
        },
    );
    phys.walls = geo.walls();
    phys
}

/// A ready-to-run gravity case.
pub fn gravity_simulation<K: GravityKind>(
    cfg: &GravityConfig<K>,
) -> Result<Simulation<2>, SimError> {
    let geo = cfg.geometry();
    let n = cfg.numerics();
    simulation(
        gravity_physics(cfg),
        geo.particles(),
        &n,
        geo.domain_bound(),
    )
}

/// A ready-to-run impact simulation.
pub fn impact_simulation(cfg: &ImpactConfig) -> Result<Simulation<2>, SimError> {
    let phys = impact_physics(cfg);
    let geo = impact_geometry(cfg);
    let t_end = cfg.t_end.unwrap_or(3.0 * cfg.l / cfg.u);
    let domain = geo.domain_bound(t_end, phys.h());
    let n = cfg.numerics();
    simulation(phys, geo.particles(), &n, domain)
}

/// One rank of a distributed impact run (collective; see [`Simulation::into_rank`]).
pub fn impact_simulation_distributed(
    cfg: &ImpactConfig,
    comm: Arc<dyn Comm>,
    partition: crate::dist::Partition,
) -> Result<Simulation<2>, SimError> {
    impact_simulation(cfg)?.into_rank(comm, partition)
}

/// The 3D drop's physics: the central force, its numerics (K = 10 in α-SPH's μ).
pub fn drop3d_physics(cfg: &Drop3dConfig) -> Physics<3> {
    physics(
        &cfg.numerics(),
        cfg.r / cfg.resolution as f64,
        cfg.c0(),
        BodyForce::Central { b2: cfg.b * cfg.b },
    )
}

pub fn drop3d_geometry(cfg: &Drop3dConfig) -> Drop3dGeometry {
    Drop3dGeometry {
        r: cfg.r,
        b: cfg.b,
        a0: cfg.a0,
        rho0: cfg.numerics.rho0,
        c0: cfg.c0(),
        resolution: cfg.resolution,
    }
}

/// The 3D drop's period T (from its ODE) and the run's end time.
pub fn drop3d_times(cfg: &Drop3dConfig) -> (f64, f64) {
    period_and_end(cfg, Drop3dOde::period(cfg.r, cfg.b, cfg.a0))
}

/// A ready-to-run 3D drop.
pub fn drop3d_simulation(cfg: &Drop3dConfig) -> Result<Simulation<3>, SimError> {
    let phys = drop3d_physics(cfg);
    let geo = drop3d_geometry(cfg);
    let domain = geo.domain_bound(phys.h());
    let n = cfg.numerics();
    simulation(phys, geo.particles(), &n, domain)
}

pub fn impact3d_geometry(cfg: &Impact3dConfig) -> Impact3dGeometry {
    Impact3dGeometry {
        l: cfg.l,
        h: cfg.h,
        w: cfg.w.expect("validated"),
        u: cfg.u,
        rho0: cfg.numerics.rho0,
        resolution: cfg.resolution,
        wall: cfg.wall,
    }
}

/// The 3D impact's physics (no body force, c0 = U/mach; the wall of the one-box variant).
pub fn impact3d_physics(cfg: &Impact3dConfig) -> Physics<3> {
    let mut phys = physics(
        &cfg.numerics(),
        cfg.l / cfg.resolution as f64,
        cfg.c0(),
        BodyForce::None,
    );
    phys.walls = impact3d_geometry(cfg).walls();
    phys
}

/// A ready-to-run 3D impact.
pub fn impact3d_simulation(cfg: &Impact3dConfig) -> Result<Simulation<3>, SimError> {
    let phys = impact3d_physics(cfg);
    let geo = impact3d_geometry(cfg);
    let t_end = cfg.t_end.unwrap_or(3.0 * cfg.l / cfg.u);
    let domain = geo.domain_bound(t_end, phys.h());
    let n = cfg.numerics();
    simulation(phys, geo.particles(), &n, domain)
}

/// Case-specific observables written to `probes.csv`, with the numbers they add to
/// `summary.json`.
trait CaseProbe<const D: usize> {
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
    fn summarize(&self, _s: &mut Summary) {}
}

/// max(a, b), NaN if either is: a non-finite probe must not read as a small error.
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

fn strings(h: &[&str]) -> Vec<String> {
    h.iter().map(|s| s.to_string()).collect()
}

/// The impact's probe (2D and 3D): E_m and the analytic plateau E_m0(1 − ΔE/E0).
struct ImpactProbe {
    loss: f64,
    e_m0: f64,
    last: f64,
}

impl<const D: usize> CaseProbe<D> for ImpactProbe {
    fn header(&self) -> Vec<String> {
        strings(IMPACT_PROBE_HEADER)
    }

    fn state(&self) -> Vec<f64> {
        vec![self.last]
    }

    fn restore(&mut self, v: &[f64]) -> anyhow::Result<()> {
        let [l] = v else {
            anyhow::bail!("the checkpoint's probe state does not match the case");
        };
        self.last = *l;
        Ok(())
    }

    fn row(&mut self, sim: &Simulation<D>, _p: &Particles<D>) -> Vec<f64> {
        let e_m = sim.ledger.energies.e_m();
        self.last = e_m / self.e_m0;
        // the incompressible loss is instantaneous at t = 0⁺
        let exact = if sim.t > 0.0 {
            self.e_m0 * (1.0 - self.loss)
        } else {
            self.e_m0
        };
        vec![sim.t, e_m, exact]
    }

    fn summarize(&self, s: &mut Summary) {
        s.e_m_final_over_e_m0 = Some(self.last);
        s.e_m_plateau_over_e_m0 = Some(1.0 - self.loss);
    }
}

/// The header of the 3D drop's `probes.csv` (issue 17's interface).
pub const DROP3D_PROBE_HEADER: &[&str] = &["t", "a", "b", "c", "a_exact", "b_exact", "c_exact"];

/// The 3D drop's probe: the second-moment semi-axes and the ODE's.
struct Drop3dProbe {
    ode: Drop3dOde,
    r: f64,
    a_err_max: f64,
}

impl CaseProbe<3> for Drop3dProbe {
    fn header(&self) -> Vec<String> {
        strings(DROP3D_PROBE_HEADER)
    }

    fn state(&self) -> Vec<f64> {
        let o = &self.ode;
        let mut v = vec![o.t];
        v.extend(o.a);
        v.extend(o.rates);
        v.push(self.a_err_max);
        v
    }

    fn restore(&mut self, v: &[f64]) -> anyhow::Result<()> {
        let [t, a0, a1, a2, r0, r1, r2, err] = v else {
            anyhow::bail!("the checkpoint's probe state does not match the case");
        };
        self.ode.t = *t;
        self.ode.a = [*a0, *a1, *a2];
        self.ode.rates = [*r0, *r1, *r2];
        self.a_err_max = *err;
        Ok(())
    }

    fn row(&mut self, sim: &Simulation<3>, p: &Particles<3>) -> Vec<f64> {
        self.ode.advance_to(sim.t);
        let a = semi_axes_3d(p);
        // the largest error of the three axes
        for k in 0..3 {
            self.a_err_max = nan_max(self.a_err_max, (a[k] - self.ode.a[k]).abs() / self.r);
        }
        let mut row = vec![sim.t];
        row.extend(a);
        row.extend(self.ode.a);
        row
    }

    fn summarize(&self, s: &mut Summary) {
        s.period = Some(s.time_unit);
        s.a_error_max = Some(self.a_err_max);
    }
}

/// The 2D cases' probes.
enum Probe {
    Drop {
        ode: DropOde,
        r: f64,
        a_err_max: f64,
    },
    /// The gravity cases (docs/physics.md §10): stateless probes of the current state.
    Gravity { geo: GravityGeometry },
    /// A user-described tank: pressure probes (Shepard over fluid and images) and surface
    /// gauges (the highest particle within Δx/2 of x, plus Δx/2).
    User {
        header: Vec<String>,
        points: Vec<Vector<2>>,
        gauges: Vec<f64>,
        dx: f64,
    },
}

/// The headers of the gravity cases' `probes.csv` (issue 18's interface).
pub const TANK_PROBE_HEADER: &[&str] = &["t", "p_floor", "surface_y", "max_speed"];
pub const WAVE_PROBE_HEADER: &[&str] = &["t", "eta_left", "E_k"];
pub const DAM_PROBE_HEADER: &[&str] = &["t", "front_x", "column_height_now"];
pub const DAM_WALL_PROBE_HEADER: &[&str] = &["t", "p_P1", "p_P2"];

/// The probes of a gravity case at the current state.
fn gravity_row(geo: &GravityGeometry, sim: &Simulation<2>, p: &Particles<2>) -> Vec<f64> {
    let (phys, dx) = (&sim.phys, geo.dx);
    match geo.case {
        GravityCase::HydrostaticTank => {
            let floor = Vector([0.5 * geo.tank_length, 0.0]);
            let umax = p.vel.iter().map(|u| u.norm()).fold(0.0, f64::max);
            vec![
                sim.t,
                grav::pressure_probe(phys, p, floor),
                grav::surface_height(p, dx, 0.0, geo.tank_length),
                umax,
            ]
        }
        GravityCase::StandingWave => vec![
            sim.t,
            grav::column_top(p, dx, 0.0) - geo.height,
            sim.ledger.energies.e_k,
        ],
        GravityCase::DamBreak => vec![sim.t, grav::front(p, dx), grav::column_top(p, dx, 0.0)],
        GravityCase::DamBreakWall => {
            let mut row = vec![sim.t];
            for sensor in geo.sensors() {
                let sum: f64 = sensor
                    .iter()
                    .map(|&x| grav::pressure_probe(phys, p, x))
                    .sum();
                row.push(sum / sensor.len() as f64);
            }
            row
        }
    }
}

/// The reference numbers of a gravity case for summary.json.
fn gravity_reference(geo: &GravityGeometry) -> serde_json::Value {
    let rho_g_h = geo.rho0 * geo.g * geo.height;
    match geo.case {
        GravityCase::HydrostaticTank => serde_json::json!({
            "p_floor_exact": hydrostatic_pressure(0.0, geo.height, geo.g, geo.rho0, geo.c0),
            "rho0_g_H": rho_g_h,
        }),
        GravityCase::StandingWave => {
            let omega = standing_wave_omega(geo.height, geo.g);
            serde_json::json!({
                "omega_linear": omega,
                "period_linear": 2.0 * std::f64::consts::PI / omega,
                "amplitude": 0.5 * geo.epsilon * geo.height,
                "E0": geo.rho0 * geo.g * geo.epsilon.powi(2) * geo.height.powi(2)
                    * geo.tank_length / 16.0,
            })
        }
        GravityCase::DamBreak => serde_json::json!({
            "martin_moyce_T_Z": MARTIN_MOYCE.to_vec(),
            "column_width": geo.width,
        }),
        GravityCase::DamBreakWall => serde_json::json!({
            "sensor_heights_over_H": grav::DAM_WALL_SENSORS.to_vec(),
            "rho0_g_H": rho_g_h,
        }),
    }
}

impl CaseProbe<2> for Probe {
    fn header(&self) -> Vec<String> {
        let fixed: &[&str] = match self {
            Probe::Drop { .. } => DROP_PROBE_HEADER,
            Probe::Gravity { geo } => match geo.case {
                GravityCase::HydrostaticTank => TANK_PROBE_HEADER,
                GravityCase::StandingWave => WAVE_PROBE_HEADER,
                GravityCase::DamBreak => DAM_PROBE_HEADER,
                GravityCase::DamBreakWall => DAM_WALL_PROBE_HEADER,
            },
            Probe::User { header, .. } => return header.clone(),
        };
        strings(fixed)
    }

    /// The internal state, for checkpoints.
    fn state(&self) -> Vec<f64> {
        match self {
            Probe::Drop { ode, a_err_max, .. } => vec![ode.t, ode.big_a, ode.a, *a_err_max],
            Probe::Gravity { .. } | Probe::User { .. } => vec![],
        }
    }

    fn restore(&mut self, v: &[f64]) -> anyhow::Result<()> {
        match (self, v) {
            (Probe::Drop { ode, a_err_max, .. }, [t, big_a, a, err]) => {
                ode.t = *t;
                ode.big_a = *big_a;
                ode.a = *a;
                *a_err_max = *err;
            }
            (Probe::Gravity { .. } | Probe::User { .. }, []) => {}
            _ => anyhow::bail!("the checkpoint's probe state does not match the case"),
        }
        Ok(())
    }

    fn row(&mut self, sim: &Simulation<2>, p: &Particles<2>) -> Vec<f64> {
        match self {
            Probe::Drop { ode, r, a_err_max } => {
                ode.advance_to(sim.t);
                let (a, b, ea, eb) = semi_axes(p);
                *a_err_max = nan_max(*a_err_max, (a - ode.a).abs() / *r);
                vec![sim.t, a, b, ode.a, ode.b(), ea, eb]
            }
            Probe::Gravity { geo } => gravity_row(geo, sim, p),
            Probe::User {
                points, gauges, dx, ..
            } => {
                let mut row = vec![sim.t];
                for &x in points.iter() {
                    row.push(grav::pressure_probe(&sim.phys, p, x));
                }
                for &x in gauges.iter() {
                    // NaN where the column is dry
                    let top = grav::column_top(p, *dx, x - 0.5 * *dx);
                    row.push(if top.is_finite() { top } else { f64::NAN });
                }
                row
            }
        }
    }

    fn summarize(&self, s: &mut Summary) {
        match self {
            Probe::Drop { a_err_max, .. } => {
                s.period = Some(s.time_unit);
                s.a_error_max = Some(*a_err_max);
            }
            Probe::Gravity { geo } => s.reference = Some(gravity_reference(geo)),
            Probe::User { .. } => {}
        }
    }
}

/// A case ready to run.
struct Prepared<const D: usize> {
    sim: Simulation<D>,
    t_end: f64,
    /// The time unit of the figures: the period T (drop) or L/U (impact).
    time_unit: f64,
    time_unit_name: &'static str,
    probe: Box<dyn CaseProbe<D>>,
    description: String,
}

/// A prepared case of either dimension.
enum AnyPrepared {
    Two(Prepared<2>),
    Three(Prepared<3>),
}

fn prepare_gravity<K: GravityKind>(c: &GravityConfig<K>) -> Result<Prepared<2>, SimError> {
    let sim = gravity_simulation(c)?;
    let geo = c.geometry();
    let t_end = c.t_end.expect("validated");
    let unit = c.time_unit();
    let unit_name = if geo.case == GravityCase::DamBreak {
        "√(a/2g)"
    } else {
        "√(H/g)"
    };
    Ok(Prepared {
        t_end,
        time_unit: unit,
        time_unit_name: unit_name,
        description: format!(
            "{}, {} particles, resolution {}, c0 = {:.4}, {} walls ({:?} slip), {}, {}, \
             t_end = {t_end:.4} ({:.2} {unit_name})",
            K::NAME,
            sim.particles.len(),
            c.resolution,
            c.c0(),
            sim.phys.walls.walls.len(),
            c.slip,
            c.numerics.scheme.label(),
            crate::io::config::integrator_label(c.numerics.integrator),
            t_end / unit
        ),
        probe: Box::new(Probe::Gravity { geo }),
        sim,
    })
}

/// A tank the user described: its blocks on the lattice with the hydrostatic pressure of the
/// vertical gravity below each block's surface, its walls, its probes.
fn prepare_user_tank(c: &crate::io::config::TankConfig) -> Result<Prepared<2>, SimError> {
    let n = c.numerics();
    let c0 = c.c0.expect("validated");
    let g = Vector(c.gravity);
    let mut phys = physics(&n, c.dx, c0, BodyForce::Gravity { g });
    phys.walls = c.walls().expect("validated");
    let mut p = crate::particles::Particles::default();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for b in &c.fluid {
        let cells = |a: [f64; 2]| ((a[1] - a[0]) / c.dx).round().max(1.0) as usize;
        let block = grav::HydrostaticBlock {
            origin: [b.x[0], b.y[0]],
            cells: [cells(b.x), cells(b.y)],
            dx: c.dx,
            surface: b.surface.unwrap_or(b.y[1]),
            // the hydrostatic pressure of the vertical gravity (none if it points up)
            g: (-c.gravity[1]).max(0.0),
            rho0: c.numerics.rho0,
            c0,
        };
        block.fill(&mut p, |_, _| Vector(b.velocity));
        lo = [lo[0].min(b.x[0]), lo[1].min(b.y[0])];
        hi = [hi[0].max(b.x[1]), hi[1].max(b.y[1])];
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let domain = (
        Vector([lo[0] - 10.0 * span, lo[1] - 10.0 * span]),
        Vector([hi[0] + 10.0 * span, hi[1] + 10.0 * span]),
    );
    let ts = TimeStep {
        cfl: n.cfl,
        fixed: n.dt,
    };
    let sim = Simulation::new(phys, p, n.integrator, ts, n.skin_over_h, Some(domain))?;
    let depth = c.depth().max(c.dx);
    let unit = (depth / c.g().max(1e-300)).sqrt();
    let header: Vec<String> = std::iter::once("t".to_string())
        .chain(c.probe.iter().map(|p| p.name.clone()))
        .chain(c.gauge.iter().map(|g| g.name.clone()))
        .collect();
    Ok(Prepared {
        t_end: c.t_end,
        time_unit: unit,
        time_unit_name: "√(d/g)",
        description: format!(
            "tank, {} particles in {} blocks, dx = {}, c0 = {c0:.4}, {} walls, {}, {}, t_end = {}",
            sim.particles.len(),
            c.fluid.len(),
            c.dx,
            c.wall.len(),
            c.numerics.scheme.label(),
            crate::io::config::integrator_label(c.numerics.integrator),
            c.t_end
        ),
        probe: Box::new(Probe::User {
            header,
            points: c.probe.iter().map(|p| Vector(p.at)).collect(),
            gauges: c.gauge.iter().map(|g| g.x).collect(),
            dx: c.dx,
        }),
        sim,
    })
}

fn prepare(cfg: &CaseConfig) -> Result<AnyPrepared, SimError> {
    if let Some(p) = crate::with_gravity_case!(cfg, |c| Some(prepare_gravity(c)), None) {
        return p.map(AnyPrepared::Two);
    }
    Ok(match cfg {
        CaseConfig::Drop(c) => {
            let (period, t_end) = drop_times(c);
            let sim = drop_simulation(c)?;
            AnyPrepared::Two(Prepared {
                t_end,
                time_unit: period,
                time_unit_name: "T",
                probe: Box::new(Probe::Drop {
                    ode: DropOde::new(c.r, c.b, c.a0),
                    r: c.r,
                    a_err_max: 0.0,
                }),
                description: format!(
                    "oscillating_drop, {} particles, R/Δx = {}, {}, {}, t_end = {t_end:.4} \
                     ({:.2} periods)",
                    sim.particles.len(),
                    c.resolution,
                    c.numerics.scheme.label(),
                    crate::io::config::integrator_label(c.numerics.integrator),
                    t_end / period
                ),
                sim,
            })
        }
        CaseConfig::Drop3d(c) => {
            let (period, t_end) = drop3d_times(c);
            let sim = drop3d_simulation(c)?;
            AnyPrepared::Three(Prepared {
                t_end,
                time_unit: period,
                time_unit_name: "T",
                probe: Box::new(Drop3dProbe {
                    ode: Drop3dOde::new(c.r, c.b, c.a0),
                    r: c.r,
                    a_err_max: 0.0,
                }),
                description: format!(
                    "oscillating_drop_3d, {} particles, R/Δx = {}, {}, {}, t_end = {t_end:.4} \
                     ({:.2} periods)",
                    sim.particles.len(),
                    c.resolution,
                    c.numerics.scheme.label(),
                    crate::io::config::integrator_label(c.numerics.integrator),
                    t_end / period
                ),
                sim,
            })
        }
        CaseConfig::Impact(c) => {
            let t_end = c.t_end.unwrap_or(3.0 * c.l / c.u);
            let sim = impact_simulation(c)?;
            let e_m0 = sim.ledger.energies.e_m();
            AnyPrepared::Two(Prepared {
                t_end,
                time_unit: c.l / c.u,
                time_unit_name: "L/U",
                probe: Box::new(ImpactProbe {
                    loss: energy_loss_ratio(c.l / c.h),
                    e_m0,
                    last: 1.0,
                }),
                description: format!(
                    "patch_impact, {} particles, L/Δx = {}, L/H = {}, Ma = {}, {}, {}, \
                     t_end = {t_end:.4} ({:.2} L/U)",
                    sim.particles.len(),
                    c.resolution,
                    c.l / c.h,
                    c.mach,
                    c.numerics.scheme.label(),
                    crate::io::config::integrator_label(c.numerics.integrator),
                    t_end * c.u / c.l
                ),
                sim,
            })
        }
        CaseConfig::Impact3d(c) => {
            let t_end = c.t_end.unwrap_or(3.0 * c.l / c.u);
            let sim = impact3d_simulation(c)?;
            let e_m0 = sim.ledger.energies.e_m();
            let w = c.w.expect("validated");
            AnyPrepared::Three(Prepared {
                t_end,
                time_unit: c.l / c.u,
                time_unit_name: "L/U",
                probe: Box::new(ImpactProbe {
                    loss: energy_loss_ratio_3d(c.l, c.h, w),
                    e_m0,
                    last: 1.0,
                }),
                description: format!(
                    "patch_impact_3d, {} particles, L/Δx = {}, L × H × W = {} × {} × {w}, Ma = {}, \
                     {}, {}, t_end = {t_end:.4} ({:.2} L/U)",
                    sim.particles.len(),
                    c.resolution,
                    c.l,
                    c.h,
                    c.mach,
                    c.numerics.scheme.label(),
                    crate::io::config::integrator_label(c.numerics.integrator),
                    t_end * c.u / c.l
                ),
                sim,
            })
        }
        CaseConfig::UserTank(c) => AnyPrepared::Two(prepare_user_tank(c)?),
        _ => unreachable!("the gravity cases are prepared above"),
    })
}

#[derive(Serialize, Debug, Clone)]
pub struct Summary {
    pub case: String,
    pub parameters: serde_json::Value,
    pub status: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    pub particles: usize,
    pub steps: u64,
    pub t: f64,
    pub t_end: f64,
    /// The drop's period T (only for the drop).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    /// The time unit of the figures: T (drop) or L/U (impact).
    pub time_unit: f64,
    pub time_unit_name: String,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub pair_interactions_per_s: f64,
    pub pair_interactions: u64,
    /// Neighbour lists built at step starts, and rebuilt inside steps (skin exceeded).
    pub list_builds: u64,
    pub mid_step_rebuilds: u64,
    /// Particles found behind a wall and reflected back (the safety net; 0 in a sound run).
    pub wall_reflections: u64,
    pub threads: usize,
    /// Ranks of a distributed run (1: one process).
    pub ranks: usize,
    pub version: String,
    pub e_m0: f64,
    pub e_tot_drift_over_e_m0: f64,
    pub q_delta_over_e_m0: f64,
    pub e_c_change_over_e_m0: f64,
    /// Drop: max |a − a_exact|/R over the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a_error_max: Option<f64>,
    /// Impact: final E_m/E_m0 and the analytic plateau 1 − ΔE/E0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_m_final_over_e_m0: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_m_plateau_over_e_m0: Option<f64>,
    pub heap_bytes_per_particle: f64,
    /// The gravity cases' reference numbers (exact floor pressure, linear ω, Martin & Moyce).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<serde_json::Value>,
    /// Q_s and Q̂_s (the heats of the wall powers) over E_m0.
    pub q_s_over_e_m0: f64,
    pub q_s_hat_over_e_m0: f64,
}

/// Options of a run that are not physics.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    pub quiet: bool,
    /// Also write `particles_initial.csv` and `particles_final.csv` (x, y, u, v, ρ, p, m, id).
    pub particles_csv: bool,
    /// Times at which to write `particles_snapNNN.csv` (the step is shortened to land on them;
    /// `snapshots.csv` lists index and time).
    pub snapshot_times: Vec<f64>,
}

/// Run a configuration, writing its outputs into `opts.out`. A diverged run still writes
/// `summary.json` (status "diverged") and returns an error.
pub fn run_case(cfg: &CaseConfig, opts: &RunOptions) -> anyhow::Result<Summary> {
    run_with(cfg, opts, None, None)
}

/// [`run_case`] as one rank of a distributed run (collective: every rank calls it with the
/// same configuration and options and its own `comm`). Rank 0 writes the outputs, which are
/// those of the one-process run byte for byte (energy.csv, probes.csv, checkpoints; summary.json
/// records the ranks; ParaView snapshots in pieces, one per rank, with a .pvtu index). Not yet
/// in distributed runs: the particle CSV files of the studies.
pub fn run_case_on(
    cfg: &CaseConfig,
    opts: &RunOptions,
    comm: Arc<dyn Comm>,
) -> anyhow::Result<Summary> {
    if comm.size() > 1 && (opts.particles_csv || !opts.snapshot_times.is_empty()) {
        anyhow::bail!("particle CSV files are not written by distributed runs yet");
    }
    run_with(cfg, opts, None, Some(comm))
}

/// Continue the run of a directory from its `checkpoint.bin` (written by `checkpoint_every`
/// or on Ctrl-C). The outputs continue exactly as if the run had never stopped.
pub fn resume_run(dir: &Path, quiet: bool) -> anyhow::Result<Summary> {
    resume_with(dir, quiet, &[])
}

/// Resume with `overrides` of the duration (`t_end`, `periods`) or the thread count: extend a
/// finished run, or continue on another machine. A completed run without a longer duration is
/// not recomputed: it says so.
pub fn resume_with(
    dir: &Path,
    quiet: bool,
    overrides: &[(String, toml::Value)],
) -> anyhow::Result<Summary> {
    resume_on(dir, quiet, overrides, None)
}

/// [`resume_with`] on the ranks of `comm` (collective; None: one process): a checkpoint of a
/// run on any number of ranks, or of a one-process run, continues on any number of ranks
/// with the same bits.
pub fn resume_on(
    dir: &Path,
    quiet: bool,
    overrides: &[(String, toml::Value)],
    comm: Option<Arc<dyn Comm>>,
) -> anyhow::Result<Summary> {
    let opts = RunOptions {
        out: dir.to_path_buf(),
        quiet,
        particles_csv: false,
        snapshot_times: Vec::new(),
    };
    resume_into_on(&opts, overrides, comm)
}

/// Resume the run in `opts.out` with the extra outputs of `opts` (the particle CSVs and
/// snapshots a study asks for: those written before the checkpoint are kept).
pub fn resume_into(
    opts: &RunOptions,
    overrides: &[(String, toml::Value)],
) -> anyhow::Result<Summary> {
    resume_into_on(opts, overrides, None)
}

fn resume_into_on(
    opts: &RunOptions,
    overrides: &[(String, toml::Value)],
    comm: Option<Arc<dyn Comm>>,
) -> anyhow::Result<Summary> {
    let dir = &opts.out;
    let ckpt = Checkpoint::read(&dir.join("checkpoint.bin"))?;
    let cfg = CaseConfig::from_toml_str_with(
        &ckpt.config_toml,
        "the checkpoint's configuration",
        overrides,
    )?;
    if let Ok(text) = std::fs::read_to_string(dir.join("summary.json"))
        && let Ok(s) = serde_json::from_str::<serde_json::Value>(&text)
        && s["status"] == "completed"
    {
        let done = s["t"].as_f64().unwrap_or(0.0);
        let t_end = preflight_t_end(&cfg)?;
        if t_end <= done * (1.0 + 1e-12) {
            anyhow::bail!(
                "the run in {} is complete (t = {done}); to extend it: deltasph resume {} --set \
                 t_end=… (or periods=…) beyond it",
                dir.display(),
                dir.display()
            );
        }
    }
    run_with(&cfg, opts, Some(ckpt), comm)
}

fn run_with(
    cfg: &CaseConfig,
    opts: &RunOptions,
    resume: Option<Checkpoint>,
    comm: Option<Arc<dyn Comm>>,
) -> anyhow::Result<Summary> {
    let out = &opts.out;
    // one run at a time in a directory (held until the run returns; by rank 0)
    let _lock = on_root(
        comm.as_deref(),
        || format!("set up {}", out.display()),
        || {
            std::fs::create_dir_all(out)
                .with_context(|| format!("cannot create output directory {}", out.display()))?;
            crate::io::rundir::lock(out)
        },
    )?;
    let threads = match cfg.numerics().threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    pool.install(|| match prepare(cfg).map_err(|e| anyhow::anyhow!("{e}"))? {
        AnyPrepared::Two(p) => run_inner(cfg, p, out, threads, opts, resume, comm),
        AnyPrepared::Three(p) => run_inner(cfg, p, out, threads, opts, resume, comm),
    })
}

fn run_inner<const D: usize>(
    cfg: &CaseConfig,
    prepared: Prepared<D>,
    out: &Path,
    threads: usize,
    opts: &RunOptions,
    resume: Option<Checkpoint>,
    comm: Option<Arc<dyn Comm>>,
) -> anyhow::Result<Summary> {
    let root = comm.as_ref().is_none_or(|c| c.rank() == 0);
    let ranks = comm.as_ref().map_or(1, |c| c.size());
    // the ranks but the first write nothing (and say nothing)
    let quiet = opts.quiet || !root;
    let Prepared {
        mut sim,
        t_end,
        time_unit,
        time_unit_name,
        probe,
        description,
    } = prepared;
    let numerics = cfg.numerics();
    let (e_m0, e_c0, wall_before) = match &resume {
        None => (sim.ledger.energies.e_m(), sim.ledger.energies.e_c, 0.0),
        Some(c) => {
            restore(&mut sim, c)?;
            (c.run.e_m0, c.run.e_c0, c.run.wall_s)
        }
    };
    match (&comm, &resume) {
        (Some(c), None) => {
            sim = sim
                .into_rank(c.clone(), crate::dist::Partition::Balanced)
                .map_err(|e| anyhow::anyhow!("{e}"))?
        }
        // the one-process state of the checkpoint, continued by the ranks
        (Some(c), Some(_)) => {
            sim = sim
                .into_rank_resumed(c.clone(), crate::dist::Partition::Balanced)
                .map_err(|e| anyhow::anyhow!("checkpoint state: {e}"))?
        }
        (None, _) => {}
    }
    if let Some(c) = &resume {
        // check every table before cutting any: a failed resume leaves them as they are (rank
        // 0's files: the other ranks follow their lengths and hashes)
        on_root(
            comm.as_deref(),
            || format!("resume {}", out.display()),
            || check_tables(out, c, &probe.header(), &sim),
        )?;
    }
    let setup = observers::Setup {
        out,
        root,
        ranks,
        resume: resume.as_ref(),
    };
    let every = numerics.energy_every;
    // the outputs, in the order they see each state (the snapshot before the rows)
    let mut obs: Vec<Box<dyn Observer<D>>> = Vec::new();
    let log = if root {
        RunLog::open(&out.join("run.log"), resume.is_some())?
    } else {
        RunLog::none()
    };
    let start = Instant::now();
    obs.push(Box::new(observers::Progress::new(
        quiet,
        t_end,
        sim.t,
        log.handle(),
        start,
    )));
    obs.push(Box::new(observers::Snapshots::new(
        &setup,
        numerics.snapshot_every,
    )?));
    obs.push(Box::new(observers::EnergyCsv::new(&setup, every)?));
    obs.push(Box::new(observers::ProbeCsv::new(&setup, every, probe)?));
    if let Some(w) = observers::WallForceCsv::new(&setup, &sim, every)? {
        obs.push(Box::new(w));
    }
    if opts.particles_csv || !opts.snapshot_times.is_empty() {
        obs.push(Box::new(observers::ParticleCsv::new(
            &setup,
            &sim,
            opts.particles_csv,
            &opts.snapshot_times,
        )?));
    }
    let mut ckpt = observers::Checkpointer::new(&setup, cfg.to_toml(), numerics.checkpoint_every);
    let mut log = log;
    // the set-up succeeded: a summary of an earlier run (or of the interrupted part) is stale
    let summary_path = out.join("summary.json");
    if root && summary_path.exists() {
        std::fs::remove_file(&summary_path)
            .with_context(|| format!("cannot remove stale {}", summary_path.display()))?;
    }
    // the resolved configuration of a new run, and the header in run.log (what the terminal
    // shows, also when it is quiet or not a terminal)
    if resume.is_none() && root {
        let p = out.join("config.toml");
        write_atomic(&p, cfg.to_toml().as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    log.line(
        quiet,
        &format!(
            "deltasph {VERSION}: {} {description}, {}{}",
            if resume.is_some() {
                "resuming"
            } else {
                "running"
            },
            match (ranks, threads) {
                (1, 1) => "1 thread".to_string(),
                (1, t) => format!("{t} threads"),
                (r, t) => format!("{r} ranks × {t} thread{}", if t == 1 { "" } else { "s" }),
            },
            if resume.is_some() {
                format!(" from t = {:.6}, step {}", sim.t, sim.step)
            } else {
                String::new()
            }
        ),
    );
    let totals = |start: Instant| (e_m0, e_c0, wall_before + start.elapsed().as_secs_f64());
    let result: Result<(), LoopErr> = (|| {
        loop {
            let done = sim.t >= t_end * (1.0 - 1e-12);
            // an interrupt checkpoints the state before this step's rows and snapshot (as every
            // checkpoint): the resumed run writes them, once (all ranks stop at the same step)
            let stop = match &comm {
                Some(c) => c.any(interrupted()),
                None => interrupted(),
            };
            if !done && stop {
                let sig = match INTERRUPT_SIGNAL.load(Ordering::SeqCst) {
                    15 => "SIGTERM",
                    1 => "SIGHUP",
                    _ => "interrupt",
                };
                log.line(
                    quiet,
                    &format!("{sig}: step finished, writing a checkpoint"),
                );
                ckpt.write(&sim, &obs, totals(start))?;
                return Err(LoopErr::Interrupted);
            }
            // the periodic checkpoints, and one of the end state (so that `resume --set
            // t_end=…` can extend the finished run); the checkpoint holds the list's build
            // positions: a resumed run rebuilds the same list, so this run need not rebuild
            if done || ckpt.due(sim.t) {
                ckpt.write(&sim, &obs, totals(start))?;
            }
            for o in obs.iter_mut() {
                o.on_state(&mut sim, done)?;
            }
            if done {
                return Ok(());
            }
            // land exactly on the next snapshot or checkpoint time, if any
            let target = obs
                .iter()
                .map(|o| o.next_time())
                .fold(t_end.min(ckpt.next_time()), f64::min);
            sim.step(Some(target))?;
            for o in obs.iter_mut() {
                o.after_step(&sim)?;
            }
        }
    })();
    {
        let mut fin = observers::Finish {
            result: &result,
            log: &mut log,
            quiet,
        };
        for o in obs.iter_mut() {
            o.on_finish(&mut sim, &mut fin)?;
        }
    }
    let wall = wall_before + start.elapsed().as_secs_f64();
    let (status, message) = match &result {
        Ok(()) => ("completed".to_string(), None),
        Err(LoopErr::Sim(e)) => ("diverged".to_string(), Some(e.to_string())),
        Err(LoopErr::Interrupted) => (
            "interrupted".to_string(),
            Some(format!(
                "interrupted at step {}, t = {:.6e}; continue with `deltasph resume {}`",
                sim.step,
                sim.t,
                out.display()
            )),
        ),
        Err(LoopErr::Io(e)) => {
            return Err(anyhow::anyhow!("cannot write to {}: {e}", out.display()));
        }
    };
    let l = &sim.ledger;
    let mut summary = Summary {
        case: cfg.name().to_string(),
        parameters: serde_json::to_value(cfg)?,
        status,
        message,
        particles: sim.global_len(),
        steps: sim.step,
        t: sim.t,
        t_end,
        period: None,
        time_unit,
        time_unit_name: time_unit_name.into(),
        wall_s: wall,
        particle_steps_per_s: sim.stats.particle_steps as f64 / wall,
        pair_interactions_per_s: sim.stats.pair_interactions as f64 / wall,
        pair_interactions: sim.stats.pair_interactions,
        list_builds: sim.stats.list_builds,
        mid_step_rebuilds: sim.stats.mid_step_rebuilds,
        wall_reflections: sim.stats.wall_reflections,
        threads,
        ranks,
        version: VERSION.into(),
        e_m0,
        // (the energy table's observer sets it from its first row)
        e_tot_drift_over_e_m0: 0.0,
        q_delta_over_e_m0: l.q_delta / e_m0,
        e_c_change_over_e_m0: (l.energies.e_c - e_c0) / e_m0,
        a_error_max: None,
        e_m_final_over_e_m0: None,
        e_m_plateau_over_e_m0: None,
        heap_bytes_per_particle: sim.heap_bytes() as f64 / sim.owned().max(1) as f64,
        reference: None,
        q_s_over_e_m0: l.q_s / e_m0,
        q_s_hat_over_e_m0: l.q_s_hat / e_m0,
    };
    for o in &obs {
        o.summarize(&sim, &mut summary);
    }
    // a completed run whose energy budget did not close, or with a non-finite headline, is
    // "suspect": reported as such, never as a plain success
    if summary.status == "completed"
        && let Some(why) = suspect_reason(&summary)
    {
        summary.status = "suspect".into();
        summary.message = Some(why);
    }
    let json = serde_json::to_string_pretty(&summary)?;
    if root {
        write_atomic(&summary_path, json.as_bytes())
            .with_context(|| format!("cannot write {}", summary_path.display()))?;
    }
    log.line(quiet, &summary_line(&summary));
    if let Some(m) = summary
        .message
        .as_deref()
        .filter(|_| summary.status == "diverged")
    {
        log.write(m);
    }
    if summary.status == "suspect" {
        log.line(
            false,
            &format!(
                "warning: {} ({})",
                summary.message.as_deref().unwrap_or("suspect result"),
                summary_path.display()
            ),
        );
    }
    match result {
        Ok(()) => Ok(summary),
        Err(e) => Err(anyhow::anyhow!("{e}")),
    }
}

/// Put the checkpoint's state into `sim` (one process: the ranks adopt it afterwards).
fn restore<const D: usize>(sim: &mut Simulation<D>, c: &Checkpoint) -> anyhow::Result<()> {
    let list: Vec<Vector<D>> = c
        .list_positions
        .chunks_exact(D)
        .map(|x| Vector(std::array::from_fn(|k| x[k])))
        .collect();
    let list = (!list.is_empty()).then_some(&list[..]);
    let particles = c
        .particles
        .to_particles::<D>()
        .map_err(|e| anyhow::anyhow!("checkpoint state: {e}"))?;
    let h = c.heats;
    let heats = [h.q_delta, h.q_nu, h.q_s, h.q_s_hat];
    sim.restore(particles, c.t, c.step, c.last_dt, heats, c.stats, list)
        .map_err(|e| anyhow::anyhow!("checkpoint state: {e}"))
}

/// Whether the tables in `out` are the ones the checkpoint's run wrote, up to its lengths
/// (energy.csv, probes.csv; wall_forces.csv, a row beside every energy row, when present).
fn check_tables<const D: usize>(
    out: &Path,
    c: &Checkpoint,
    probe_header: &[String],
    sim: &Simulation<D>,
) -> anyhow::Result<()> {
    let probe_header: Vec<&str> = probe_header.iter().map(|s| s.as_str()).collect();
    let energy = out.join("energy.csv");
    [
        (&energy, ENERGY_HEADER, c.energy),
        (&out.join("probes.csv"), &probe_header[..], c.probes),
    ]
    .into_iter()
    .try_for_each(|(path, header, k)| {
        CsvWriter::check_resumable(path, header, k.bytes, k.hash)
            .with_context(|| format!("cannot resume {}", out.display()))
    })?;
    let forces = out.join(observers::WALL_FORCES);
    if !sim.phys.walls.is_empty() && forces.exists() {
        let header = sim.phys.walls.force_header(D);
        let header: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
        CsvWriter::rows_in(&energy, c.energy.bytes)
            .and_then(|rows| CsvWriter::rows_length(&forces, &header, rows))
            .with_context(|| format!("cannot resume {}", out.display()))?;
    }
    Ok(())
}

/// The last line of a run on the terminal and in run.log.
fn summary_line(s: &Summary) -> String {
    format!(
        "{}: {} steps in {:.2} s ({:.3e} particle-steps/s, {:.3e} pairs/s); E_tot drift {:.3e} \
         E_m0, Q_δ {:.3e} E_m0{}",
        s.status,
        s.steps,
        s.wall_s,
        s.particle_steps_per_s,
        s.pair_interactions_per_s,
        s.e_tot_drift_over_e_m0,
        s.q_delta_over_e_m0,
        match (s.a_error_max, s.e_m_final_over_e_m0) {
            (Some(a), _) => format!(", max |a − a_exact|/R {a:.3e}"),
            (_, Some(e)) => format!(
                ", E_m/E_m0 {e:.4} (analytic plateau {:.4})",
                s.e_m_plateau_over_e_m0.unwrap_or(f64::NAN)
            ),
            _ => String::new(),
        }
    )
}

/// Run `f` on rank 0 only (in one process: run it), and agree on its outcome (collective): rank
/// 0 gets `f`'s result, the other ranks `None`, or an error naming `what` if `f` failed on rank
/// 0, so that no rank goes on alone (file-system set-up: rank 0 owns the output directory).
pub fn on_root<T>(
    comm: Option<&dyn crate::comm::Comm>,
    what: impl FnOnce() -> String,
    f: impl FnOnce() -> anyhow::Result<T>,
) -> anyhow::Result<Option<T>> {
    let root = comm.is_none_or(|c| c.rank() == 0);
    let result = if root { f().map(Some) } else { Ok(None) };
    match comm {
        Some(c) if c.any(result.is_err()) && result.is_ok() => {
            anyhow::bail!("rank 0 could not {} (its message says why)", what())
        }
        _ => result,
    }
}

/// Runs estimated to need more steps than this (at their first Δt) are refused: far beyond any
/// SPH run (ours take 1e3–1e5), the sign of a unit or parameter mistake.
pub const MAX_STEPS: f64 = 1e9;

/// Bytes per particle a run needs at its peak, with margin (measured: 459 B peak RSS per
/// particle in 2D at 500k particles, docs/performance.md).
pub const BYTES_PER_PARTICLE: f64 = 600.0;

/// What a run will be, checked before anything is written (`deltasph run --dry-run` prints it).
#[derive(Clone, Debug)]
pub struct Preflight {
    pub case: String,
    pub particles: usize,
    pub first_dt: f64,
    pub t_end: f64,
    pub steps: f64,
    pub threads: usize,
    pub memory_bytes: f64,
    pub wall_s: f64,
}

impl Preflight {
    pub fn report(&self) -> String {
        format!(
            "case {}\nparticles {}\nfirst time step {:.4e}\nt_end {:.6}\nsteps ≈ {:.0} (at the \
             first Δt)\nthreads {}\nmemory ≈ {:.1} MiB\nwall time ≈ {} (at 1e6 particle-steps/s \
             per thread; δ-SPH RK4 measures 1.1–1.5e6)\n",
            self.case,
            self.particles,
            self.first_dt,
            self.t_end,
            self.steps,
            self.threads,
            self.memory_bytes / (1024.0 * 1024.0),
            human_time(self.wall_s)
        )
    }
}

fn human_time(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 3.0 * 86400.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} days", s / 86400.0)
    }
}

/// The memory this machine has available (MemAvailable of /proc/meminfo), if known.
fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// The end time a configuration runs to.
pub(crate) fn preflight_t_end(cfg: &CaseConfig) -> anyhow::Result<f64> {
    Ok(match cfg {
        CaseConfig::Drop(c) => drop_times(c).1,
        CaseConfig::Impact(c) => c.t_end.unwrap_or(3.0 * c.l / c.u),
        CaseConfig::Drop3d(c) => drop3d_times(c).1,
        CaseConfig::Impact3d(c) => c.t_end.unwrap_or(3.0 * c.l / c.u),
        CaseConfig::UserTank(c) => c.t_end,
        other => crate::with_gravity_case!(other, |c| c.t_end.unwrap_or(0.0), 0.0),
    })
}

/// Refuse a run of ~`particles` that would not fit in `available` bytes (90% of them).
pub fn check_memory(case: &str, particles: f64, available: f64) -> anyhow::Result<()> {
    let memory = particles * BYTES_PER_PARTICLE;
    if memory > 0.9 * available {
        anyhow::bail!(
            "{case}: ~{particles:.3e} particles need ~{:.1} GiB, this machine has {:.1} GiB \
             available: lower `resolution`",
            memory / f64::powi(1024.0, 3),
            available / f64::powi(1024.0, 3)
        );
    }
    Ok(())
}

/// Check a configuration before running it: its size against the machine's memory (before
/// allocating), the derived quantities (c0, h, masses, energies, the first Δt) against
/// overflow and underflow, and the output intervals against the first Δt (an interval shorter
/// than Δt would shorten every step to land on it).
pub fn preflight(cfg: &CaseConfig) -> anyhow::Result<Preflight> {
    let est = crate::reproduce::estimated_particles(cfg);
    if let Some(avail) = available_memory() {
        check_memory(cfg.name(), est, avail)?;
    }
    match prepare(cfg).map_err(|e| anyhow::anyhow!("{e}"))? {
        AnyPrepared::Two(p) => preflight_of(cfg, p),
        AnyPrepared::Three(p) => preflight_of(cfg, p),
    }
}

fn preflight_of<const D: usize>(cfg: &CaseConfig, p: Prepared<D>) -> anyhow::Result<Preflight> {
    let mut sim = p.sim;
    let (phys, parts) = (&sim.phys, &sim.particles);
    let (mmin, mmax) = parts
        .mass
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &m| (a.min(m), b.max(m)));
    let e = sim.ledger.energies;
    let sane = |v: f64| v.is_finite() && v.abs() >= 1e-150 && v.abs() <= 1e150;
    for (what, v) in [
        ("the sound speed c0", phys.c0),
        ("the smoothing length h", phys.h()),
        ("the smallest particle mass", mmin),
        ("the largest particle mass", mmax),
        ("the reference density rho0", phys.rho0),
    ] {
        if !sane(v) {
            anyhow::bail!(
                "{}: {what} is {v:e}, outside [1e-150, 1e150]: the lengths, speeds and densities \
                 of the case (R, L, H, U, rho0, resolution, c0_factor, mach) overflow or \
                 underflow double precision; rescale them",
                cfg.name()
            );
        }
    }
    let e_total = e.e_k.abs() + e.e_p.abs() + e.e_c.abs();
    if !(e_total.is_finite() && e_total <= 1e250) {
        anyhow::bail!(
            "{}: the initial energy is {e_total:e}: the case's scales overflow; rescale them",
            cfg.name()
        );
    }
    let dt = sim.next_dt().map_err(|e| anyhow::anyhow!("{e}"))?;
    if !(dt.is_finite() && dt > 0.0 && p.t_end / dt <= MAX_STEPS) {
        anyhow::bail!(
            "{}: the first time step is {dt:e} for t_end = {:e}: ~{:.1e} steps, more than \
             {MAX_STEPS:e} (the run would not end); check dt, cfl, alpha, mu and the case's \
             scales (`--dry-run` shows the estimate)",
            cfg.name(),
            p.t_end,
            p.t_end / dt
        );
    }
    let n = cfg.numerics();
    for (key, v) in [
        ("snapshot_every", n.snapshot_every),
        ("checkpoint_every", n.checkpoint_every),
    ] {
        if let Some(v) = v
            && v < dt
        {
            anyhow::bail!(
                "{}: `{key}` = {v:e} is shorter than the first time step {dt:e}: each step would \
                 be shortened to land on it (allowed: at least one time step; outputs land on \
                 their times exactly, so they shorten the step before each)",
                cfg.name()
            );
        }
    }
    let steps = p.t_end / dt;
    let threads = match n.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    };
    Ok(Preflight {
        case: cfg.name().into(),
        particles: sim.particles.len(),
        first_dt: dt,
        t_end: p.t_end,
        steps,
        threads,
        memory_bytes: sim.particles.len() as f64 * BYTES_PER_PARTICLE,
        wall_s: sim.particles.len() as f64 * steps / (1e6 * threads as f64),
    })
}

/// The error of a run that completed with a `suspect` result (the CLI exits with 3).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SuspectRun(pub String);

/// Set by the Ctrl-C handler: the run finishes its step, checkpoints and stops.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// The signal that asked the run to stop (SIGINT 2, SIGTERM 15 or SIGHUP 1; 0 for none): the run
/// finishes its step, checkpoints and writes an "interrupted" summary; the process then exits
/// with 128 + the signal, as shells expect.
pub static INTERRUPT_SIGNAL: AtomicUsize = AtomicUsize::new(0);

/// True once SIGINT, SIGTERM or SIGHUP arrived (or [`INTERRUPTED`] was set).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst) || INTERRUPT_SIGNAL.load(Ordering::SeqCst) != 0
}
