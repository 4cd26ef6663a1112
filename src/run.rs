//! Running a configured case end to end: build the simulation, advance it, write
//! `energy.csv`, `probes.csv` and (last, atomically) `summary.json`.

use crate::cases::oscillating_drop::{DropGeometry, DropOde, semi_axes};
use crate::io::config::{DropConfig, SchemeKind};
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

pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("DELTASPH_GIT"), ")");

/// The physics of a drop configuration.
pub fn drop_physics(cfg: &DropConfig) -> Physics<2> {
    let dx = cfg.r / cfg.resolution as f64;
    let h = cfg.h_over_dx * dx;
    let c0 = cfg.c0();
    let k = viscous_k(2);
    let (form, delta, mu) = match cfg.scheme {
        SchemeKind::Standard => (Form::Standard, 0.0, cfg.mu),
        SchemeKind::Delta => (Form::Delta, cfg.delta, cfg.mu),
        // μ = αρ0hc0/K (PHYSICS.md §3, α-SPH)
        SchemeKind::Alpha => (
            Form::Standard,
            0.0,
            cfg.mu + cfg.alpha * cfg.rho0 * h * c0 / k,
        ),
    };
    Physics {
        form,
        kernel: Wendland::new(h),
        c0,
        rho0: cfg.rho0,
        delta,
        mu,
        body: BodyForce::Central { b2: cfg.b * cfg.b },
    }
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

#[derive(Serialize, Debug, Clone)]
pub struct Summary {
    pub case: String,
    pub parameters: DropConfig,
    pub status: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    pub particles: usize,
    pub steps: u64,
    pub t: f64,
    pub t_end: f64,
    pub period: f64,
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
    pub a_error_max: f64,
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

/// Run a drop configuration, writing its outputs into `opts.out`. A diverged run still writes
/// `summary.json` (status "diverged") and returns an error.
pub fn run_drop(cfg: &DropConfig, opts: &RunOptions) -> anyhow::Result<Summary> {
    let out = &opts.out;
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create output directory {}", out.display()))?;
    let summary_path = out.join("summary.json");
    if summary_path.exists() {
        std::fs::remove_file(&summary_path)
            .with_context(|| format!("cannot remove stale {}", summary_path.display()))?;
    }
    let threads = if cfg.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        cfg.threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    pool.install(|| run_drop_inner(cfg, out, threads, opts))
}

fn run_drop_inner(
    cfg: &DropConfig,
    out: &Path,
    threads: usize,
    opts: &RunOptions,
) -> anyhow::Result<Summary> {
    let quiet = opts.quiet;
    let (period, t_end) = drop_times(cfg);
    let mut energy = CsvWriter::create(&out.join("energy.csv"), ENERGY_HEADER)
        .with_context(|| format!("cannot write {}", out.join("energy.csv").display()))?;
    let mut probes = CsvWriter::create(&out.join("probes.csv"), DROP_PROBE_HEADER)
        .with_context(|| format!("cannot write {}", out.join("probes.csv").display()))?;
    let start = Instant::now();
    let mut sim = drop_simulation(cfg).map_err(|e| anyhow::anyhow!("{e}"))?;
    if opts.particles_csv {
        write_particles(&out.join("particles_initial.csv"), &sim)?;
    }
    let e_m0 = sim.ledger.energies.e_m();
    let e_c0 = sim.ledger.energies.e_c;
    let mut e_tot0 = None;
    let mut ode = DropOde::new(cfg.r, cfg.b, cfg.a0);
    let mut a_err_max: f64 = 0.0;
    let mut last_log = Instant::now();
    let every = cfg.energy_every;
    if !quiet {
        eprintln!(
            "deltasph {VERSION}: oscillating_drop, {} particles, R/Δx = {}, {:?} scheme, {:?}, \
             t_end = {t_end:.4} ({:.2} periods), {threads} threads",
            sim.particles.len(),
            cfg.resolution,
            cfg.scheme,
            cfg.integrator,
            t_end / period
        );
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
                ode.advance_to(sim.t);
                let (a, b, ea, eb) = semi_axes(&sim.particles);
                a_err_max = a_err_max.max((a - ode.a).abs() / cfg.r);
                probes
                    .row(&[sim.t, a, b, ode.a, ode.b(), ea, eb])
                    .map_err(LoopErr::Io)?;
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
        case: cfg.case.clone(),
        parameters: cfg.clone(),
        status,
        message,
        particles: sim.particles.len(),
        steps: sim.step,
        t: sim.t,
        t_end,
        period,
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
        a_error_max: a_err_max,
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
             E_tot drift {:.3e} E_m0, Q_δ {:.3e} E_m0, max |a − a_exact|/R {:.3e}",
            summary.status,
            summary.steps,
            summary.particle_steps_per_s,
            summary.pair_interactions_per_s,
            summary.e_tot_drift_over_e_m0,
            summary.q_delta_over_e_m0,
            summary.a_error_max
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
