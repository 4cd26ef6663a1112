//! Running a configured case end to end: build the simulation, advance it, write
//! `energy.csv`, `probes.csv` and (last, atomically) `summary.json`.

use crate::cases::oscillating_drop::{DropGeometry, DropOde, semi_axes};
use crate::cases::patch_impact::{ImpactGeometry, energy_loss_ratio};
use crate::io::config::{CaseConfig, DropConfig, ImpactConfig, Numerics, SchemeKind};
use crate::io::{CsvWriter, write_atomic};
use crate::kernel::Wendland;
use crate::scheme::{BodyForce, Form, Physics, viscous_k};
use crate::sim::{SimError, Simulation};
use crate::timestep::TimeStep;
use anyhow::Context;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The header of `energy.csv` (DESIGN.md output contract).
pub const ENERGY_HEADER: &[&str] = &[
    "t", "step", "dt", "E_k", "E_p", "E_c", "E_m", "Q_delta", "Q_nu", "Q_s", "E_tot", "P_delta",
    "P_nu", "P_s", "P_s_hat",
];

/// The header of the drop's `probes.csv`.
pub const DROP_PROBE_HEADER: &[&str] =
    &["t", "a", "b", "a_exact", "b_exact", "a_extent", "b_extent"];

/// The header of the impact's `probes.csv`.
pub const IMPACT_PROBE_HEADER: &[&str] = &["t", "E_m", "E_m_exact"];

pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("DELTASPH_GIT"), ")");

/// The physics of a case: scheme, δ, μ (α-SPH: μ = αρ0hc0/K, PHYSICS.md §3) from the numerics.
pub fn physics(n: &Numerics, dx: f64, c0: f64, body: BodyForce<2>) -> Physics<2> {
    let h = n.h_over_dx * dx;
    let (form, delta, mu) = match n.scheme {
        SchemeKind::Standard => (Form::Standard, 0.0, n.mu),
        SchemeKind::Delta => (Form::Delta, n.delta, n.mu),
        SchemeKind::Alpha => (
            Form::Standard,
            0.0,
            n.mu + n.alpha * n.rho0 * h * c0 / viscous_k(2),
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
    }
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
        rho0: cfg.rho0,
        c0: cfg.c0(),
        resolution: cfg.resolution,
    }
}

/// The drop's period T (from the analytic ODE) and the run's end time.
pub fn drop_times(cfg: &DropConfig) -> (f64, f64) {
    let period = DropOde::period(cfg.r, cfg.b, cfg.a0);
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
    let ts = TimeStep {
        cfl: cfg.cfl.unwrap_or(2.0),
        fixed: cfg.dt,
    };
    Simulation::new(
        phys,
        geo.particles(),
        cfg.integrator,
        ts,
        cfg.skin_over_h,
        Some(domain),
    )
}

pub fn impact_geometry(cfg: &ImpactConfig) -> ImpactGeometry {
    ImpactGeometry {
        l: cfg.l,
        h: cfg.h,
        u: cfg.u,
        rho0: cfg.rho0,
        resolution: cfg.resolution,
    }
}

/// The physics of an impact configuration (no body force, c0 = U/mach).
pub fn impact_physics(cfg: &ImpactConfig) -> Physics<2> {
    physics(
        &cfg.numerics(),
        cfg.l / cfg.resolution as f64,
        cfg.c0(),
        BodyForce::None,
    )
}

/// A ready-to-run impact simulation.
pub fn impact_simulation(cfg: &ImpactConfig) -> Result<Simulation<2>, SimError> {
    let phys = impact_physics(cfg);
    let geo = impact_geometry(cfg);
    let t_end = cfg.t_end.unwrap_or(3.0 * cfg.l / cfg.u);
    let domain = geo.domain_bound(t_end, phys.h());
    let n = cfg.numerics();
    let ts = TimeStep {
        cfl: n.cfl,
        fixed: n.dt,
    };
    Simulation::new(
        phys,
        geo.particles(),
        n.integrator,
        ts,
        n.skin_over_h,
        Some(domain),
    )
}

/// Case-specific observables written to `probes.csv`.
enum Probe {
    Drop {
        ode: DropOde,
        r: f64,
        a_err_max: f64,
    },
    Impact {
        loss: f64,
        e_m0: f64,
        last: f64,
    },
}

impl Probe {
    fn header(&self) -> &'static [&'static str] {
        match self {
            Probe::Drop { .. } => DROP_PROBE_HEADER,
            Probe::Impact { .. } => IMPACT_PROBE_HEADER,
        }
    }

    fn row(&mut self, sim: &Simulation<2>) -> Vec<f64> {
        match self {
            Probe::Drop { ode, r, a_err_max } => {
                ode.advance_to(sim.t);
                let (a, b, ea, eb) = semi_axes(&sim.particles);
                *a_err_max = a_err_max.max((a - ode.a).abs() / *r);
                vec![sim.t, a, b, ode.a, ode.b(), ea, eb]
            }
            Probe::Impact { loss, e_m0, last } => {
                let e_m = sim.ledger.energies.e_m();
                *last = e_m / *e_m0;
                // the incompressible loss is instantaneous at t = 0⁺
                let exact = if sim.t > 0.0 {
                    *e_m0 * (1.0 - *loss)
                } else {
                    *e_m0
                };
                vec![sim.t, e_m, exact]
            }
        }
    }
}

/// A case ready to run.
struct Prepared {
    sim: Simulation<2>,
    t_end: f64,
    /// The time unit of the figures: the period T (drop) or L/U (impact).
    time_unit: f64,
    time_unit_name: &'static str,
    probe: Probe,
    description: String,
}

fn prepare(cfg: &CaseConfig) -> Result<Prepared, SimError> {
    match cfg {
        CaseConfig::Drop(c) => {
            let (period, t_end) = drop_times(c);
            let sim = drop_simulation(c)?;
            Ok(Prepared {
                t_end,
                time_unit: period,
                time_unit_name: "T",
                probe: Probe::Drop {
                    ode: DropOde::new(c.r, c.b, c.a0),
                    r: c.r,
                    a_err_max: 0.0,
                },
                description: format!(
                    "oscillating_drop, {} particles, R/Δx = {}, {:?} scheme, {:?}, t_end = {t_end:.4} \
                     ({:.2} periods)",
                    sim.particles.len(),
                    c.resolution,
                    c.scheme,
                    c.integrator,
                    t_end / period
                ),
                sim,
            })
        }
        CaseConfig::Impact(c) => {
            let t_end = c.t_end.unwrap_or(3.0 * c.l / c.u);
            let sim = impact_simulation(c)?;
            let e_m0 = sim.ledger.energies.e_m();
            Ok(Prepared {
                t_end,
                time_unit: c.l / c.u,
                time_unit_name: "L/U",
                probe: Probe::Impact {
                    loss: energy_loss_ratio(c.l / c.h),
                    e_m0,
                    last: 1.0,
                },
                description: format!(
                    "patch_impact, {} particles, L/Δx = {}, L/H = {}, Ma = {}, {:?} scheme, {:?}, \
                     t_end = {t_end:.4} ({:.2} L/U)",
                    sim.particles.len(),
                    c.resolution,
                    c.l / c.h,
                    c.mach,
                    c.scheme,
                    c.integrator,
                    t_end * c.u / c.l
                ),
                sim,
            })
        }
    }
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
    pub threads: usize,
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
}

/// Options of a run that are not physics.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    pub quiet: bool,
    /// Also write `particles_initial.csv` and `particles_final.csv` (x, y, u, v, ρ, p, m, id).
    pub particles_csv: bool,
}

/// Run a drop configuration (see [`run_case`]).
pub fn run_drop(cfg: &DropConfig, opts: &RunOptions) -> anyhow::Result<Summary> {
    run_case(&CaseConfig::Drop(cfg.clone()), opts)
}

/// Run a configuration, writing its outputs into `opts.out`. A diverged run still writes
/// `summary.json` (status "diverged") and returns an error.
pub fn run_case(cfg: &CaseConfig, opts: &RunOptions) -> anyhow::Result<Summary> {
    let out = &opts.out;
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create output directory {}", out.display()))?;
    let summary_path = out.join("summary.json");
    if summary_path.exists() {
        std::fs::remove_file(&summary_path)
            .with_context(|| format!("cannot remove stale {}", summary_path.display()))?;
    }
    let threads = match cfg.numerics().threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    pool.install(|| run_drop_inner(cfg, out, threads, opts))
}

fn run_drop_inner(
    cfg: &CaseConfig,
    out: &Path,
    threads: usize,
    opts: &RunOptions,
) -> anyhow::Result<Summary> {
    let quiet = opts.quiet;
    let Prepared {
        mut sim,
        t_end,
        time_unit,
        time_unit_name,
        mut probe,
        description,
    } = prepare(cfg).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut energy = CsvWriter::create(&out.join("energy.csv"), ENERGY_HEADER)
        .with_context(|| format!("cannot write {}", out.join("energy.csv").display()))?;
    let mut probes = CsvWriter::create(&out.join("probes.csv"), probe.header())
        .with_context(|| format!("cannot write {}", out.join("probes.csv").display()))?;
    let start = Instant::now();
    if opts.particles_csv {
        write_particles(&out.join("particles_initial.csv"), &sim)?;
    }
    let e_m0 = sim.ledger.energies.e_m();
    let e_c0 = sim.ledger.energies.e_c;
    let mut e_tot0 = None;
    let mut last_log = Instant::now();
    let every = cfg.numerics().energy_every;
    if !quiet {
        eprintln!("deltasph {VERSION}: {description}, {threads} threads");
    }
    let result: Result<(), LoopErr> = (|| {
        loop {
            let done = sim.t >= t_end * (1.0 - 1e-12);
            if sim.step % every == 0 || done {
                sim.evaluate()?;
                let l = &sim.ledger;
                let e = l.energies;
                let e_tot = l.e_tot();
                e_tot0.get_or_insert(e_tot);
                energy
                    .row(&[
                        sim.t,
                        sim.step as f64,
                        sim.last_dt,
                        e.e_k,
                        e.e_p,
                        e.e_c,
                        e.e_m(),
                        l.q_delta,
                        l.q_nu,
                        l.q_s,
                        e_tot,
                        l.powers.p_delta,
                        l.powers.p_nu,
                        l.powers.p_s,
                        l.powers.p_s_hat,
                    ])
                    .map_err(LoopErr::Io)?;
                probes.row(&probe.row(&sim)).map_err(LoopErr::Io)?;
            }
            if done {
                return Ok(());
            }
            sim.step(Some(t_end))?;
            if !quiet && last_log.elapsed().as_secs_f64() > 5.0 {
                last_log = Instant::now();
                let wall = start.elapsed().as_secs_f64();
                let frac = sim.t / t_end;
                eprintln!(
                    "  t = {:.4} / {t_end:.4} ({:.1}%), step {}, {:.3e} particle-steps/s, ETA {:.0} s",
                    sim.t,
                    100.0 * frac,
                    sim.step,
                    sim.stats.particle_steps as f64 / wall,
                    wall * (1.0 - frac) / frac.max(1e-12)
                );
            }
        }
    })();
    let wall = start.elapsed().as_secs_f64();
    let (status, message) = match &result {
        Ok(()) => ("completed".to_string(), None),
        Err(LoopErr::Sim(e)) => ("diverged".to_string(), Some(e.to_string())),
        Err(LoopErr::Io(e)) => {
            return Err(anyhow::anyhow!("cannot write to {}: {e}", out.display()));
        }
    };
    let l = &sim.ledger;
    let summary = Summary {
        case: cfg.name().to_string(),
        parameters: serde_json::to_value(cfg)?,
        status,
        message,
        particles: sim.particles.len(),
        steps: sim.step,
        t: sim.t,
        t_end,
        period: matches!(probe, Probe::Drop { .. }).then_some(time_unit),
        time_unit,
        time_unit_name: time_unit_name.into(),
        wall_s: wall,
        particle_steps_per_s: sim.stats.particle_steps as f64 / wall,
        pair_interactions_per_s: sim.stats.pair_interactions as f64 / wall,
        pair_interactions: sim.stats.pair_interactions,
        threads,
        version: VERSION.into(),
        e_m0,
        e_tot_drift_over_e_m0: (l.e_tot() - e_tot0.unwrap_or(l.e_tot())) / e_m0,
        q_delta_over_e_m0: l.q_delta / e_m0,
        e_c_change_over_e_m0: (l.energies.e_c - e_c0) / e_m0,
        a_error_max: match probe {
            Probe::Drop { a_err_max, .. } => Some(a_err_max),
            _ => None,
        },
        e_m_final_over_e_m0: match probe {
            Probe::Impact { last, .. } => Some(last),
            _ => None,
        },
        e_m_plateau_over_e_m0: match probe {
            Probe::Impact { loss, .. } => Some(1.0 - loss),
            _ => None,
        },
        heap_bytes_per_particle: sim.heap_bytes() as f64 / sim.particles.len() as f64,
    };
    if opts.particles_csv {
        write_particles(&out.join("particles_final.csv"), &sim)?;
    }
    let json = serde_json::to_string_pretty(&summary)?;
    write_atomic(&out.join("summary.json"), json.as_bytes())
        .with_context(|| format!("cannot write {}", out.join("summary.json").display()))?;
    if !quiet {
        eprintln!(
            "{}: {} steps in {wall:.2} s ({:.3e} particle-steps/s, {:.3e} pairs/s); \
             E_tot drift {:.3e} E_m0, Q_δ {:.3e} E_m0{}",
            summary.status,
            summary.steps,
            summary.particle_steps_per_s,
            summary.pair_interactions_per_s,
            summary.e_tot_drift_over_e_m0,
            summary.q_delta_over_e_m0,
            match (summary.a_error_max, summary.e_m_final_over_e_m0) {
                (Some(a), _) => format!(", max |a − a_exact|/R {a:.3e}"),
                (_, Some(e)) => format!(
                    ", E_m/E_m0 {e:.4} (analytic plateau {:.4})",
                    summary.e_m_plateau_over_e_m0.unwrap_or(f64::NAN)
                ),
                _ => String::new(),
            }
        );
    }
    match result {
        Ok(()) => Ok(summary),
        Err(e) => Err(anyhow::anyhow!("{e}")),
    }
}

/// The particle state as CSV: x, y, u, v, rho, p, m, id.
pub fn write_particles(path: &Path, sim: &Simulation<2>) -> anyhow::Result<()> {
    let mut w = CsvWriter::create(path, &["x", "y", "u", "v", "rho", "p", "m", "id"])
        .with_context(|| format!("cannot write {}", path.display()))?;
    let p = &sim.particles;
    for i in 0..p.len() {
        w.row(&[
            p.pos[i][0],
            p.pos[i][1],
            p.vel[i][0],
            p.vel[i][1],
            p.rho[i],
            sim.phys.pressure(p.rho[i]),
            p.mass[i],
            p.id[i] as f64,
        ])
        .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

enum LoopErr {
    Sim(SimError),
    Io(std::io::Error),
}

impl From<SimError> for LoopErr {
    fn from(e: SimError) -> Self {
        LoopErr::Sim(e)
    }
}

impl std::fmt::Display for LoopErr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoopErr::Sim(e) => e.fmt(f),
            LoopErr::Io(e) => e.fmt(f),
        }
    }
}
