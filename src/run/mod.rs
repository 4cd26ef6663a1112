//! Running a configured case end to end: build the simulation, advance it, write
//! `energy.csv`, `probes.csv` and (last, atomically) `summary.json`.

use crate::cases::registry::CaseConfig;
use crate::comm::Comm;
use crate::io::checkpoint::Checkpoint;
use crate::io::config::{ListMode, Numerics};
use crate::io::{CsvWriter, write_atomic};
use crate::math::Vector;
use crate::sim::{SimError, Simulation};
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

pub use crate::cases::gravity::{
    DAM_PROBE_HEADER, DAM_WALL_PROBE_HEADER, TANK_PROBE_HEADER, WAVE_PROBE_HEADER, gravity_physics,
    gravity_simulation,
};
pub use crate::cases::oscillating_drop::{
    DROP_PROBE_HEADER, drop_geometry, drop_physics, drop_simulation, drop_simulation_distributed,
    drop_times,
};
pub use crate::cases::oscillating_drop_3d::{
    DROP3D_PROBE_HEADER, drop3d_geometry, drop3d_physics, drop3d_simulation, drop3d_times,
};
pub use crate::cases::patch_impact::{
    IMPACT_PROBE_HEADER, impact_geometry, impact_physics, impact_simulation,
    impact_simulation_distributed,
};
pub use crate::cases::patch_impact_3d::{impact3d_geometry, impact3d_physics, impact3d_simulation};
use crate::cases::{AnyPrepared, Case, CaseProbe, Prepared};
pub use crate::cases::{physics, simulation};
use crate::energy::{ENTRIES, LEDGER};

mod observers;
pub mod signals;
pub use crate::summary::Summary;
pub use observers::write_particles;
use observers::{LoopErr, Observer, RunLog};

/// The header of `energy.csv` (docs/architecture.md, the output contract): `t,step,dt`, the
/// energies `E_k,E_p,E_c,E_m`, the heats of the ledger's entries, `E_tot`, their powers (in the
/// order of [`LEDGER`]: `Q_delta,Q_nu,Q_s,Q_s_hat,E_tot,P_delta,P_nu,P_s,P_s_hat`).
/// `shown` says which entries have columns ([`Simulation::shows`]): a run with moving walls has
/// the work entries' columns too (`W_s` after `Q_s_hat`, `Wdot_s` after `P_s_hat`:
/// docs/physics.md §14), a run with particle shifting `Q_shift` and `P_shift` (§16); the others
/// have none of them.
pub fn energy_header(shown: &[bool; ENTRIES]) -> Vec<&'static str> {
    let mut h = vec!["t", "step", "dt", "E_k", "E_p", "E_c", "E_m"];
    let entries = || {
        LEDGER
            .iter()
            .zip(shown)
            .filter(|(_, s)| **s)
            .map(|(e, _)| e)
    };
    h.extend(entries().map(|e| e.heat));
    h.push("E_tot");
    h.extend(entries().map(|e| e.power));
    h
}

/// The row of energy.csv at the state of `sim`, in the columns of [`energy_header`] of `shown`
/// (evaluating the state first: the powers are those at the row's state).
pub fn energy_row<const D: usize>(
    sim: &mut Simulation<D>,
    shown: &[bool; ENTRIES],
) -> Result<Vec<f64>, SimError> {
    sim.evaluate()?;
    let l = &sim.ledger;
    let e = l.energies;
    let mut row = vec![
        sim.t,
        sim.step as f64,
        sim.last_dt,
        e.e_k,
        e.e_p,
        e.e_c,
        e.e_m(),
    ];
    let keep = |k: &usize| shown[*k];
    let (q, pw) = (l.heats(), l.powers.values());
    row.extend((0..LEDGER.len()).filter(keep).map(|k| q[k]));
    row.push(l.e_tot());
    row.extend((0..LEDGER.len()).filter(keep).map(|k| pw[k]));
    Ok(row)
}

/// Which of the ledger's entries the outputs of `sim` show ([`Simulation::shows`]).
pub fn shown_entries<const D: usize>(sim: &Simulation<D>) -> [bool; ENTRIES] {
    std::array::from_fn(|k| sim.shows(&LEDGER[k]))
}

/// |E_tot − E_tot0|/E_m0 above which a completed run is reported `suspect`: the budget of a
/// sound run closes to time-integration level (1e-8 to 1e-3 in every case we test; the impact at
/// CFL 0.5 ~1e-3), while the failures it flags lose or gain percents (CFL = 10: 5.2; standard SPH
/// over 12 periods: 0.44; the wall impact at CFL 2: 0.04).
pub const SUSPECT_DRIFT: f64 = 1e-2;

/// Particles put back from behind a wall or solid (summary.json's `wall_reflections`, the
/// safety net of docs/physics.md §9 and §17), per fluid particle, above which a completed run is
/// reported `suspect`: the boundary leaks. The built-in cases at their defaults and the tests'
/// resolutions stay below it (docs/user-guide.md, "Input checks and what a run reports", gives
/// the measured fractions); a small no-slip 3D dam break puts every particle back 7 times.
pub const SUSPECT_PUT_BACK: f64 = 1.0;

/// max |a − a_exact|/R (the drops' `a_error_max`) above which a completed run is reported
/// `suspect`: the result is far from its analytic reference. The paper's resolutions stay
/// below it over the 12 periods of its study (0.149, 0.087, 0.056 at R/Δx = 50, 100, 200:
/// docs/reproduction.md), h/Δx = 1 does not.
pub const SUSPECT_A_ERROR: f64 = 0.25;

/// Why a completed run's result should not be trusted, if it should not.
fn suspect_reason(s: &Summary) -> Option<String> {
    let mut figures = vec![
        ("e_tot_drift_over_e_m0", Some(s.e_tot_drift_over_e_m0)),
        ("e_c_change_over_e_m0", Some(s.e_c_change_over_e_m0)),
        ("e_m0", Some(s.e_m0)),
        ("a_error_max", s.a_error_max),
        ("e_m_final_over_e_m0", s.e_m_final_over_e_m0),
    ];
    figures.extend(
        s.heats_over_e_m0
            .iter()
            .map(|(k, &v)| (k.as_str(), Some(v))),
    );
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
    let leaks = s.wall_reflections as f64 / s.particles.max(1) as f64;
    if leaks > SUSPECT_PUT_BACK {
        return Some(format!(
            "completed, but the walls leak: {} particles were put back from behind a wall or \
             solid for {} fluid particles ({leaks:.2} each; a sound run stays below \
             {SUSPECT_PUT_BACK}, docs/physics.md §9): the boundary does not hold this flow at \
             this resolution (try a finer resolution, or boundary = \"ghost\" where the case \
             takes it)",
            s.wall_reflections, s.particles
        ));
    }
    if let Some(a) = s.a_error_max
        && a > SUSPECT_A_ERROR
    {
        return Some(format!(
            "completed, but a(t) is far from its analytic reference: max |a − a_exact|/R = \
             {a:.3} (a sound run stays below {SUSPECT_A_ERROR}); h_over_dx below 2 or a coarse \
             resolution cost this accuracy (docs/reproduction.md, \"Where the a(t) error comes \
             from\")"
        ));
    }
    None
}

pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("DELTASPH_GIT"), ")");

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
/// records the ranks; ParaView snapshots in pieces, one per rank, with a .pvtu index; the
/// particle CSV files of the studies from the particles of all ranks in the one-process order).
pub fn run_case_on(
    cfg: &CaseConfig,
    opts: &RunOptions,
    comm: Arc<dyn Comm>,
) -> anyhow::Result<Summary> {
    run_with(cfg, opts, None, Some(comm))
}

/// Continue the run of a directory from its `checkpoint.bin` (written by `checkpoint_every`
/// or on Ctrl-C), with `overrides` of the duration (`t_end`, `periods`) or the thread count:
/// extend a finished run, or continue on another machine. The outputs continue exactly as if the
/// run had never stopped. A completed run without a longer duration is not recomputed: it says
/// so.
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
/// snapshots a study asks for: those written before the checkpoint are kept), on the ranks of
/// `comm` (collective; None: one process).
pub fn resume_into_on(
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
    check_threads(cfg.numerics().threads)?;
    edited_config(dir, &ckpt.config_toml, overrides)?;
    // a run continues from its checkpoint: it cannot end before it
    if cfg.t_end() < ckpt.t * (1.0 - 1e-12) {
        let asked: Vec<String> = overrides
            .iter()
            .filter(|(k, _)| k == "t_end" || k == "periods")
            .map(|(k, v)| format!("--set {k}={v}"))
            .collect();
        anyhow::bail!(
            "resume {}: {} ends the run at t_end = {}, before the time its checkpoint reached \
             (t = {}, step {}): a run cannot go back (allowed: t_end ≥ {}, or the periods that \
             give it)",
            dir.display(),
            if asked.is_empty() {
                "the configuration".to_string()
            } else {
                asked.join(" ")
            },
            cfg.t_end(),
            ckpt.t,
            ckpt.step,
            ckpt.t
        );
    }
    if let Ok(text) = std::fs::read_to_string(dir.join("summary.json"))
        && let Ok(s) = serde_json::from_str::<serde_json::Value>(&text)
        && (s["status"] == "completed" || s["status"] == "suspect")
    {
        let done = s["t"].as_f64().unwrap_or(0.0);
        let t_end = cfg.t_end();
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

/// A run directory's config.toml is the configuration its checkpoint holds, which `resume`
/// continues: an edit of it would be ignored, so it is refused, naming each key that differs
/// (but the ones `overrides` sets, and `threads`, which does not change the results). A missing
/// config.toml is written again.
fn edited_config(
    dir: &Path,
    stored: &str,
    overrides: &[(String, toml::Value)],
) -> anyhow::Result<()> {
    let path = dir.join("config.toml");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let theirs: toml::Table = toml::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "resume {}: {} is not the run's configuration any more ({}): resume continues the \
             configuration its checkpoint holds; restore the file, or remove it (resume writes \
             it again)",
            dir.display(),
            path.display(),
            e.message().trim()
        )
    })?;
    let ours: toml::Table = toml::from_str(stored).context("the checkpoint's configuration")?;
    let set: Vec<&str> = overrides.iter().map(|(k, _)| k.as_str()).collect();
    let duration = set.contains(&"t_end") || set.contains(&"periods");
    let skipped = |k: &str| {
        k == "threads" || set.contains(&k) || (duration && (k == "t_end" || k == "periods"))
    };
    // (an edit that writes 3 for 3.0 changes nothing)
    let same = |a: Option<&toml::Value>, b: Option<&toml::Value>| match (a, b) {
        (Some(toml::Value::Integer(i)), Some(toml::Value::Float(f)))
        | (Some(toml::Value::Float(f)), Some(toml::Value::Integer(i))) => *i as f64 == *f,
        (a, b) => a == b,
    };
    let show = |v: Option<&toml::Value>| v.map_or("absent".to_string(), |v| format!("{v}"));
    let mut keys: Vec<&String> = theirs.keys().chain(ours.keys()).collect();
    keys.sort();
    keys.dedup();
    let changed: Vec<&String> = keys
        .into_iter()
        .filter(|k| !skipped(k) && !same(theirs.get(*k), ours.get(*k)))
        .collect();
    if changed.is_empty() {
        return Ok(());
    }
    let what: Vec<String> = changed
        .iter()
        .map(|k| {
            format!(
                "`{k}` = {} there, {} in the checkpoint",
                show(theirs.get(*k)),
                show(ours.get(*k))
            )
        })
        .collect();
    let advice = if changed.iter().all(|k| *k == "t_end" || *k == "periods") {
        let sets: Vec<String> = changed
            .iter()
            .filter_map(|k| theirs.get(*k).map(|v| format!("--set {k}={v}")))
            .collect();
        format!(
            "to continue to the file's end, say so: deltasph resume {} {}",
            dir.display(),
            sets.join(" ")
        )
    } else {
        format!(
            "a resumed run can change only t_end, periods and threads; to run the edited \
             configuration, start a new run from it: deltasph run {} --out NEW_DIR",
            path.display()
        )
    };
    anyhow::bail!(
        "resume {}: {} was edited after the run started ({}), but resume continues the \
         configuration its checkpoint holds: undo the edit, or {advice}",
        dir.display(),
        path.display(),
        what.join("; ")
    )
}

fn run_with(
    cfg: &CaseConfig,
    opts: &RunOptions,
    resume: Option<Checkpoint>,
    comm: Option<Arc<dyn Comm>>,
) -> anyhow::Result<Summary> {
    let out = &opts.out;
    check_threads(cfg.numerics().threads)?;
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
    pool.install(|| match prepare(cfg).map_err(|e| setup_error(cfg, e))? {
        AnyPrepared::Two(p) => run_inner(cfg, p, out, threads, opts, resume, comm),
        AnyPrepared::Three(p) => run_inner(cfg, p, out, threads, opts, resume, comm),
    })
}

/// What a run is besides its state: its case and extent, where it writes, on how many threads
/// and ranks.
struct RunInfo<'a> {
    cfg: &'a CaseConfig,
    out: &'a Path,
    t_end: f64,
    time_unit: f64,
    time_unit_name: &'static str,
    threads: usize,
    ranks: usize,
    /// Rank 0 (or the one process): the rank that writes files.
    root: bool,
    /// Nothing on the terminal (asked, or a rank but the first).
    quiet: bool,
}

/// A run's numbers from before this process: E_m0 and E_C0 of its first state and the wall
/// seconds of its earlier segments (those of the checkpoint a resumed run continues).
#[derive(Clone, Copy)]
struct Totals {
    e_m0: f64,
    e_c0: f64,
    wall_before: f64,
}

impl Totals {
    /// E_m0, E_C0 and the wall seconds of the run so far, this process having run since
    /// `start` (a checkpoint's totals).
    fn at(&self, start: Instant) -> (f64, f64, f64) {
        (self.e_m0, self.e_c0, self.wall(start))
    }

    fn wall(&self, start: Instant) -> f64 {
        self.wall_before + start.elapsed().as_secs_f64()
    }
}

/// A run from its prepared case (or its checkpoint) to its summary: the start state, the
/// observers (run/observers.rs), the time loop, the summary.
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
    let Prepared {
        sim,
        t_end,
        time_unit,
        time_unit_name,
        probe,
        description,
    } = prepared;
    let run = RunInfo {
        cfg,
        out,
        t_end,
        time_unit,
        time_unit_name,
        threads,
        ranks: comm.as_ref().map_or(1, |c| c.size()),
        root,
        // the ranks but the first write nothing (and say nothing)
        quiet: opts.quiet || !root,
    };
    let numerics = cfg.numerics();
    let (mut sim, mut totals) = start_state(sim, resume.as_ref(), comm.as_ref())?;
    if resume.is_none()
        && let Some(scale) = probe.energy_scale()
    {
        // (the case's energy scale where E_m0 is none; a resume keeps the checkpoint's)
        totals.e_m0 = scale;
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
        ranks: run.ranks,
        resume: resume.as_ref(),
    };
    let mut log = if root {
        observers::record(out, root, &["run.log"])?;
        RunLog::open(&out.join("run.log"), resume.is_some())?
    } else {
        RunLog::none()
    };
    let start = Instant::now();
    let progress = observers::Progress::new(
        run.quiet,
        t_end,
        sim.t,
        log.handle(),
        start,
        sim.stats.particle_steps,
    );
    let mut obs = open_observers(&setup, &sim, &numerics, opts, progress, probe)?;
    let mut ckpt = observers::Checkpointer::new(&setup, cfg.to_toml(), numerics.checkpoint_every);
    let summary_path = start_outputs(&run, resume.is_none())?;
    // the header in run.log (what the terminal shows, also when it is quiet or not a terminal)
    let resumed_at = resume.is_some().then_some((sim.t, sim.step));
    log.line(run.quiet, &header_line(&run, &description, resumed_at));
    let result = time_loop(
        &run,
        &mut sim,
        &mut obs,
        &mut ckpt,
        &mut log,
        comm.as_deref(),
        || totals.at(start),
    );
    finish_observers(&mut obs, &mut sim, &result, &mut log, run.quiet)?;
    let wall = totals.wall(start);
    let (status, message) = outcome(&result, &sim, out)?;
    let mut summary = summary_of(&run, &sim, totals, wall, status, message)?;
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
    publish_summary(&run, &summary, &summary_path, &mut log)?;
    match result {
        Ok(()) => Ok(summary),
        Err(e) => Err(anyhow::anyhow!("{e}")),
    }
}

/// The state a run starts from, on the ranks of `comm` if any (each takes its part): the
/// prepared one, or the checkpoint's (restored in one process, then shared by the ranks); with
/// the run's totals from before this process.
fn start_state<const D: usize>(
    mut sim: Simulation<D>,
    resume: Option<&Checkpoint>,
    comm: Option<&Arc<dyn Comm>>,
) -> anyhow::Result<(Simulation<D>, Totals)> {
    let totals = match resume {
        None => Totals {
            e_m0: sim.ledger.energies.e_m(),
            e_c0: sim.ledger.energies.e_c,
            wall_before: 0.0,
        },
        Some(c) => {
            restore(&mut sim, c)?;
            Totals {
                e_m0: c.run.e_m0,
                e_c0: c.run.e_c0,
                wall_before: c.run.wall_s,
            }
        }
    };
    match (comm, resume) {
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
    Ok((sim, totals))
}

/// The outputs of a run, in the order they see each state (the progress first, the snapshot
/// before the rows); docs/architecture.md, "How to add …", an observer.
fn open_observers<const D: usize>(
    setup: &observers::Setup,
    sim: &Simulation<D>,
    numerics: &Numerics,
    opts: &RunOptions,
    progress: observers::Progress,
    probe: Box<dyn CaseProbe<D>>,
) -> anyhow::Result<Vec<Box<dyn Observer<D>>>> {
    let every = numerics.energy_every;
    let mut obs: Vec<Box<dyn Observer<D>>> = vec![Box::new(progress)];
    obs.push(Box::new(observers::Snapshots::new(
        setup,
        numerics.snapshot_every,
    )?));
    obs.push(Box::new(observers::EnergyCsv::new(
        setup,
        every,
        shown_entries(sim),
    )?));
    obs.push(Box::new(observers::ProbeCsv::new(setup, every, probe)?));
    if let Some(w) = observers::WallForceCsv::new(setup, sim, every)? {
        obs.push(Box::new(w));
    }
    if opts.particles_csv || !opts.snapshot_times.is_empty() {
        obs.push(Box::new(observers::ParticleCsv::new(
            setup,
            sim,
            opts.particles_csv,
            &opts.snapshot_times,
        )?));
    }
    Ok(obs)
}

/// The set-up succeeded: a summary of an earlier run (or of the interrupted part) is stale, and
/// a new run writes its resolved configuration (rank 0). Returns the summary's path.
fn start_outputs(run: &RunInfo, new_run: bool) -> anyhow::Result<PathBuf> {
    let summary_path = run.out.join("summary.json");
    observers::record(run.out, run.root, &["summary.json", "config.toml"])?;
    if run.root && summary_path.exists() {
        std::fs::remove_file(&summary_path)
            .with_context(|| format!("cannot remove stale {}", summary_path.display()))?;
    }
    // (a resumed run writes it again: it may end later, or on more threads)
    if run.root
        && (new_run
            || run.cfg.to_toml().as_bytes()
                != std::fs::read(run.out.join("config.toml")).unwrap_or_default())
    {
        let p = run.out.join("config.toml");
        write_atomic(&p, run.cfg.to_toml().as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(summary_path)
}

/// The first line of a run on the terminal and in run.log (`resumed_at`: the time and step a
/// resumed run continues from).
fn header_line(run: &RunInfo, description: &str, resumed_at: Option<(f64, u64)>) -> String {
    format!(
        "deltasph {VERSION}: {} {description}, {}{}",
        if resumed_at.is_some() {
            "resuming"
        } else {
            "running"
        },
        match (run.ranks, run.threads) {
            (1, 1) => "1 thread".to_string(),
            (1, t) => format!("{t} threads"),
            (r, t) => format!("{r} ranks × {t} thread{}", if t == 1 { "" } else { "s" }),
        },
        match resumed_at {
            Some((t, step)) => format!(" from t = {t:.6}, step {step}"),
            None => String::new(),
        }
    )
}

/// The time loop (docs/architecture.md, "Data flow"): at each step start an interrupt stops the
/// run with a checkpoint, a periodic (or the final) checkpoint is written, the observers see the
/// state; then one step, landing on the next output time, and the observers see it. `totals`:
/// a checkpoint's E_m0, E_C0 and wall seconds.
fn time_loop<const D: usize>(
    run: &RunInfo,
    sim: &mut Simulation<D>,
    obs: &mut [Box<dyn Observer<D>>],
    ckpt: &mut observers::Checkpointer,
    log: &mut RunLog,
    comm: Option<&dyn Comm>,
    totals: impl Fn() -> (f64, f64, f64),
) -> Result<(), LoopErr> {
    loop {
        let done = sim.t >= run.t_end * (1.0 - 1e-12);
        // an interrupt checkpoints the state before this step's rows and snapshot (as every
        // checkpoint): the resumed run writes them, once (all ranks stop at the same step)
        let stop = match comm {
            Some(c) => c.any(interrupted()),
            None => interrupted(),
        };
        if !done && stop {
            let sig = signals::name(INTERRUPT_SIGNAL.load(Ordering::SeqCst));
            log.line(
                run.quiet,
                &format!("{sig}: step finished, writing a checkpoint"),
            );
            ckpt.write(sim, obs, totals())?;
            return Err(LoopErr::Interrupted);
        }
        // the periodic checkpoints, and one of the end state (so that `resume --set
        // t_end=…` can extend the finished run); the checkpoint holds the list's build
        // positions: a resumed run rebuilds the same list, so this run need not rebuild
        if done || ckpt.due(sim.t) {
            ckpt.write(sim, obs, totals())?;
        }
        for o in obs.iter_mut() {
            o.on_state(sim, done)?;
        }
        if done {
            return Ok(());
        }
        // land exactly on the next snapshot or checkpoint time, if any
        let target = obs
            .iter()
            .map(|o| o.next_time())
            .fold(run.t_end.min(ckpt.next_time()), f64::min);
        sim.step(Some(target))?;
        for o in obs.iter_mut() {
            o.after_step(sim)?;
        }
    }
}

/// Tell every observer how the run ended.
fn finish_observers<const D: usize>(
    obs: &mut [Box<dyn Observer<D>>],
    sim: &mut Simulation<D>,
    result: &Result<(), LoopErr>,
    log: &mut RunLog,
    quiet: bool,
) -> anyhow::Result<()> {
    let mut fin = observers::Finish { result, log, quiet };
    for o in obs.iter_mut() {
        o.on_finish(sim, &mut fin)?;
    }
    Ok(())
}

/// The status and message of a run that ended with `result`; an output that could not be
/// written is an error.
fn outcome<const D: usize>(
    result: &Result<(), LoopErr>,
    sim: &Simulation<D>,
    out: &Path,
) -> anyhow::Result<(String, Option<String>)> {
    Ok(match result {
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
    })
}

/// The summary of the run's last state, before the observers add their numbers (`wall`: the
/// wall seconds of the whole run).
fn summary_of<const D: usize>(
    run: &RunInfo,
    sim: &Simulation<D>,
    totals: Totals,
    wall: f64,
    status: String,
    message: Option<String>,
) -> anyhow::Result<Summary> {
    let (l, e_m0) = (&sim.ledger, totals.e_m0);
    Ok(Summary {
        case: run.cfg.name().to_string(),
        parameters: serde_json::to_value(run.cfg)?,
        status,
        message,
        particles: sim.global_len(),
        steps: sim.step,
        t: sim.t,
        t_end: run.t_end,
        period: None,
        time_unit: run.time_unit,
        time_unit_name: run.time_unit_name.into(),
        wall_s: wall,
        particle_steps_per_s: sim.stats.particle_steps as f64 / wall,
        pair_interactions_per_s: sim.stats.pair_interactions as f64 / wall,
        pair_interactions: sim.stats.pair_interactions,
        list_builds: sim.stats.list_builds,
        mid_step_rebuilds: sim.stats.mid_step_rebuilds,
        wall_reflections: sim.stats.wall_reflections,
        threads: run.threads,
        ranks: run.ranks,
        decomposition: sim.decomposition().map(|d| {
            let (asked, cut) = d.decomposition();
            format!("{} → {}", asked.name(), cut.name())
        }),
        version: VERSION.into(),
        e_m0,
        // (the energy table's observer sets it from its first row)
        e_tot_drift_over_e_m0: 0.0,
        e_tot_max_row_change_over_e_m0: 0.0,
        e_tot_max_row_change_t: 0.0,
        heats_over_e_m0: LEDGER
            .iter()
            .zip(l.heats())
            .filter(|(e, _)| sim.shows(e))
            .map(|(e, q)| (e.summary_key(), q / e_m0))
            .collect(),
        e_c_change_over_e_m0: (l.energies.e_c - totals.e_c0) / e_m0,
        a_error_max: None,
        e_m_final_over_e_m0: None,
        e_m_plateau_over_e_m0: None,
        heap_bytes_per_particle: sim.heap_bytes() as f64 / sim.owned().max(1) as f64,
        reference: None,
    })
}

/// Write `summary.json` (rank 0, atomically) and say how the run ended: the last line, the
/// divergence's message in run.log, the warning of a suspect result.
fn publish_summary(
    run: &RunInfo,
    summary: &Summary,
    summary_path: &Path,
    log: &mut RunLog,
) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(summary)?;
    if run.root {
        // (a third signal waits until it is in place: run/signals.rs)
        let _writing = signals::Critical::enter();
        write_atomic(summary_path, json.as_bytes())
            .with_context(|| format!("cannot write {}", summary_path.display()))?;
    }
    log.line(run.quiet, &summary_line(summary));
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
    Ok(())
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
    sim.restore(particles, c.t, c.step, c.last_dt, c.heats, c.stats, list)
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
    let energy_cols = energy_header(&shown_entries(sim));
    [
        (&energy, &energy_cols[..], c.energy),
        (&out.join("probes.csv"), &probe_header[..], c.probes),
    ]
    .into_iter()
    .try_for_each(|(path, header, k)| {
        CsvWriter::check_resumable(path, header, k.bytes, k.hash)
            .with_context(|| format!("cannot resume {}", out.display()))
    })?;
    let forces = out.join(observers::WALL_FORCES);
    if observers::has_wall_forces(&sim.phys.boundaries) && forces.exists() {
        let header = observers::wall_force_header(&sim.phys.boundaries);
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
        s.heat_over_e_m0("Q_delta"),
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

/// Bytes per particle a 2D run needs at its peak, with margin (measured: 459 B peak RSS per
/// particle at 500k particles, docs/performance.md).
pub const BYTES_PER_PARTICLE: f64 = 600.0;

/// The same in 3D, where the neighbour list holds ~400 candidates per particle (measured: 1.33 GB
/// peak RSS at 998 592 particles: 1334 B per particle over 2 steps, 1315 over 14,
/// docs/performance.md "3D").
pub const BYTES_PER_PARTICLE_3D: f64 = 1700.0;

/// The same in 3D with `neighbour_list = "compact"` (measured: 774 B per particle over 2 steps,
/// 755 over 14).
pub const BYTES_PER_PARTICLE_3D_COMPACT: f64 = 1000.0;

/// Bytes per particle at the peak of a run in `dimension` 2 or 3 with the neighbour list
/// stored as `list` asks.
pub fn bytes_per_particle(dimension: usize, list: ListMode) -> f64 {
    match (dimension, list) {
        (3, ListMode::Compact) => BYTES_PER_PARTICLE_3D_COMPACT,
        (3, ListMode::Fast) => BYTES_PER_PARTICLE_3D,
        _ => BYTES_PER_PARTICLE,
    }
}

/// Particle-steps per second and thread the dry run assumes: δ-SPH RK4 measures 1.1–1.5e6 in 2D
/// and 1.7e5 in 3D (docs/performance.md), walls and halo cost more.
pub fn assumed_rate(dimension: usize) -> f64 {
    if dimension == 3 { 1.5e5 } else { 1e6 }
}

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
    /// The dimension (which sets the particle-steps per second `wall_s` assumes).
    pub dimension: usize,
    pub wall_s: f64,
}

impl Preflight {
    pub fn report(&self) -> String {
        format!(
            "case {}\nparticles {}\nfirst time step {:.4e}\nt_end {:.6}\nsteps ≈ {:.0} (at the \
             first Δt)\nthreads {}\nmemory ≈ {:.1} MiB\nwall time ≈ {} (at {:.1e} particle-steps/s \
             per thread, δ-SPH RK4's measured rate in {}D)\n",
            self.case,
            self.particles,
            self.first_dt,
            self.t_end,
            self.steps,
            self.threads,
            self.memory_bytes / (1024.0 * 1024.0),
            human_time(self.wall_s),
            assumed_rate(self.dimension),
            self.dimension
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

/// A number of bytes in a cgroup or /proc file (`max`, or a value beyond any machine: none).
fn bytes_in(path: &str) -> Option<f64> {
    let v: f64 = std::fs::read_to_string(path).ok()?.trim().parse().ok()?;
    (v < 1e18).then_some(v)
}

/// The memory left under this process's cgroup limit (a batch job's `--mem`, a container's
/// limit): cgroup v2 `memory.max` less `memory.current`, or v1 `memory.limit_in_bytes` less
/// `memory.usage_in_bytes`, at the process's cgroup or (in a cgroup namespace) the mount's root.
fn cgroup_memory() -> Option<f64> {
    let groups = std::fs::read_to_string("/proc/self/cgroup").unwrap_or_default();
    let mut candidates = Vec::new();
    for line in groups.lines() {
        let mut f = line.splitn(3, ':');
        let (_, ctl, path) = (f.next()?, f.next()?, f.next()?);
        if ctl.is_empty() {
            candidates.push((
                format!("/sys/fs/cgroup{path}"),
                "memory.max",
                "memory.current",
            ));
        } else if ctl.split(',').any(|c| c == "memory") {
            candidates.push((
                format!("/sys/fs/cgroup/memory{path}"),
                "memory.limit_in_bytes",
                "memory.usage_in_bytes",
            ));
        }
    }
    candidates.push(("/sys/fs/cgroup".into(), "memory.max", "memory.current"));
    candidates.push((
        "/sys/fs/cgroup/memory".into(),
        "memory.limit_in_bytes",
        "memory.usage_in_bytes",
    ));
    candidates.into_iter().find_map(|(dir, limit, usage)| {
        let limit = bytes_in(&format!("{}/{limit}", dir.trim_end_matches('/')))?;
        let used = bytes_in(&format!("{}/{usage}", dir.trim_end_matches('/'))).unwrap_or(0.0);
        Some((limit - used).max(0.0))
    })
}

/// The address space a run's threads map beyond its data: the allocator's arena and the stack of
/// each compute thread and of the three others (signals, output, progress), 64 MiB each.
/// Measured under `ulimit -v` (dam_break, 2 threads): at H/Δx = 200 (~46 MiB of data) the run
/// fails below ~300 MiB of address space and completes at ~340 MiB; at 400 (~183 MiB) it fails
/// at ~410 MiB and completes at ~450 MiB.
const ADDRESS_SPACE_PER_THREAD: f64 = 64.0 * 1048576.0;

/// The address space left under `ulimit -v` (RLIMIT_AS: /proc/self/limits' "Max address space"
/// less this process's VmSize), less what the run's `threads` compute threads and its three
/// others map ([`ADDRESS_SPACE_PER_THREAD`]).
fn address_space_left(threads: usize) -> Option<f64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max address space"))?;
    let soft: f64 = line
        .trim_start_matches("Max address space")
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let size_kb: f64 = status
        .lines()
        .find(|l| l.starts_with("VmSize:"))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        .unwrap_or(0.0);
    Some((soft - size_kb * 1024.0 - ADDRESS_SPACE_PER_THREAD * (threads + 3) as f64).max(0.0))
}

/// The memory a run may use and what limits it: the smallest of the machine's available memory,
/// the cgroup's limit and the address-space limit (`ulimit -v`) of this process.
pub fn memory_budget(threads: usize) -> Option<(f64, &'static str)> {
    [
        available_memory().map(|m| (m, "this machine has")),
        cgroup_memory().map(|m| (m, "this job's cgroup memory limit leaves")),
        address_space_left(threads)
            .map(|m| (m, "this process's address-space limit (ulimit -v) leaves")),
    ]
    .into_iter()
    .flatten()
    .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// The case ready to run, its neighbour list stored as `neighbour_list` asks (from the first
/// build on: the preflight's too, and the step-by-step simulations of the Python package).
pub fn prepare(cfg: &CaseConfig) -> Result<AnyPrepared, SimError> {
    let mut p = cfg.prepare()?;
    let format = cfg.numerics().neighbour_list.format();
    match &mut p {
        AnyPrepared::Two(p) => p.sim.set_list_format(format),
        AnyPrepared::Three(p) => p.sim.set_list_format(format),
    }
    Ok(p)
}

/// Refuse a run of ~`particles` in `dimension` 2 or 3 (its list stored as `list` asks) that
/// would not fit in `available` bytes (90% of them).
pub fn check_memory(
    case: &str,
    (dimension, list): (usize, ListMode),
    particles: f64,
    available: f64,
) -> anyhow::Result<()> {
    check_memory_under(
        case,
        (dimension, list),
        particles,
        (available, "this machine has"),
        "lower `resolution`",
    )
}

/// [`check_memory`] against `available` bytes that `limit` names (the machine's memory, a
/// cgroup's or the address-space limit), `fewer` saying which key gives fewer particles.
fn check_memory_under(
    case: &str,
    (dimension, list): (usize, ListMode),
    particles: f64,
    (available, limit): (f64, &str),
    fewer: &str,
) -> anyhow::Result<()> {
    let memory = particles * bytes_per_particle(dimension, list);
    if memory > 0.9 * available {
        let hint = if dimension == 3 && list == ListMode::Fast {
            " (or set neighbour_list = \"compact\": about 60% of the memory, slower passes)"
        } else {
            ""
        };
        anyhow::bail!(
            "{case}: ~{particles:.3e} particles need ~{:.2} GiB, {limit} {:.2} GiB \
             available: {fewer}{hint}",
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
    let threads = match cfg.numerics().threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    };
    check_fits(cfg, threads)?;
    match prepare(cfg).map_err(|e| setup_error(cfg, e))? {
        AnyPrepared::Two(p) => preflight_of(cfg, p),
        AnyPrepared::Three(p) => preflight_of(cfg, p),
    }
}

/// Refuse a run of `cfg` on `threads` threads that would not fit in the memory this process
/// may use ([`memory_budget`]), before anything is allocated.
pub fn check_fits(cfg: &CaseConfig, threads: usize) -> anyhow::Result<()> {
    let est = cfg.estimated_particles();
    if let Some(budget) = memory_budget(threads) {
        let list = cfg.numerics().neighbour_list;
        // (a tank file sets its size by the spacing `dx`, the other cases by `resolution`)
        let fewer = if matches!(cfg, CaseConfig::UserTank(_)) {
            "raise `dx`"
        } else {
            "lower `resolution`"
        };
        check_memory_under(cfg.name(), (cfg.dimension(), list), est, budget, fewer)?;
    }
    Ok(())
}

/// The error of a case that could not be set up: a state outside the solver's bounds before any
/// step is the input's (the keys to change), not a divergence.
fn setup_error(cfg: &CaseConfig, e: SimError) -> anyhow::Error {
    match e {
        SimError::Diverged {
            step: 0,
            id,
            reason,
            ..
        } => initial_state_error(cfg, id, &reason),
        e => anyhow::anyhow!("{e}"),
    }
}

fn initial_state_error(cfg: &CaseConfig, id: u32, reason: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{}: the initial state is outside what the solver runs (particle id {id} {reason}, before \
         any step): {}",
        cfg.name(),
        initial_state_hint(cfg)
    )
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
    // a state outside the solver's bounds before any step is the input's, not a divergence
    if let Err(SimError::Diverged { id, reason, .. }) = sim.check_state() {
        return Err(initial_state_error(cfg, id, &reason));
    }
    let dt = sim
        .next_dt()
        .map_err(|e| anyhow::anyhow!("{}: {e}: {}", cfg.name(), initial_state_hint(cfg)))?;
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
        // the owned particles (the periodic copies of docs/physics.md §13 count in the memory
        // and the work below, not here)
        particles: sim.owned(),
        first_dt: dt,
        t_end: p.t_end,
        steps,
        threads,
        memory_bytes: sim.particles.len() as f64
            * bytes_per_particle(D, cfg.numerics().neighbour_list),
        dimension: D,
        wall_s: sim.particles.len() as f64 * steps / (assumed_rate(D) * threads as f64),
    })
}

/// The keys to change when a case's initial state is outside the solver's bounds (a density
/// ratio outside (0.5, 2), a non-finite value): weak compressibility needs ρ0c0² far above the
/// case's pressures and c0 ≥ ~10× its speeds (the choices of c0 in docs/physics.md §6, §7,
/// §10), so the sound speed is too small for the forces or speeds asked.
fn initial_state_hint(cfg: &CaseConfig) -> String {
    let change = match cfg {
        CaseConfig::Drop(_) | CaseConfig::Drop3d(_) => {
            "raise `c0_factor` (c0 = c0_factor·A0·R; default 15), or bring `A0` (which scales \
             c0), `B` and `R` back to the drop's scales (default 1)"
        }
        CaseConfig::Impact(_) | CaseConfig::Impact3d(_) => {
            "lower `mach` (U/c0; default 0.01), or bring `U` back to the case's scale"
        }
        CaseConfig::Tank(_)
        | CaseConfig::Wave(_)
        | CaseConfig::DamBreak(_)
        | CaseConfig::DamBreakWall(_)
        | CaseConfig::DamBreak3d(_) => {
            "raise `c0_factor` (c0 = c0_factor·√(g·depth); default 10, 20 for the dam breaks)"
        }
        CaseConfig::UserTank(_) => {
            "raise `c0` (or leave it out: 10·√(|g|·depth)), or lower `gravity` or the blocks' \
             `velocity`"
        }
        _ => "raise `c0`, or lower the case's speeds",
    };
    format!(
        "the sound speed is too small for the case's pressures and speeds (weak \
         compressibility needs ρ0c0² far above them): {change}"
    )
}

/// Refuse more than 4 threads per core of this machine (0: all cores): the one check of every
/// thread count, whichever command asks (`run`, `resume`, `bench`, `validate`, `reproduce`).
pub fn check_threads(threads: usize) -> anyhow::Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if threads > 4 * cores {
        anyhow::bail!(
            "threads = {threads}: more than 4× this machine's {cores} cores (allowed: 0 for all \
             cores, or 1 to {})",
            4 * cores
        );
    }
    Ok(())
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

/// Where the run of this process is: its simulated time, end and step, published by the
/// progress observer after every step (and at its start) for a library caller that shows the
/// progress itself (the Python package, python/); the terminal's bar shows the same numbers.
/// A process runs one case at a time through it (the caller's to ensure).
pub struct LiveProgress {
    t: AtomicU64,
    t_end: AtomicU64,
    step: AtomicU64,
}

impl LiveProgress {
    /// (t, t_end, step) of the latest state published (zeros before any run).
    pub fn get(&self) -> (f64, f64, u64) {
        (
            f64::from_bits(self.t.load(Ordering::Relaxed)),
            f64::from_bits(self.t_end.load(Ordering::Relaxed)),
            self.step.load(Ordering::Relaxed),
        )
    }

    /// Back to zeros (before a run: its state is unknown until it starts).
    pub fn clear(&self) {
        self.set(0.0, 0.0, 0);
    }

    pub(crate) fn set(&self, t: f64, t_end: f64, step: u64) {
        self.t.store(t.to_bits(), Ordering::Relaxed);
        self.t_end.store(t_end.to_bits(), Ordering::Relaxed);
        self.step.store(step, Ordering::Relaxed);
    }
}

/// The progress of the run in this process ([`LiveProgress`]).
pub static LIVE: LiveProgress = LiveProgress {
    t: AtomicU64::new(0),
    t_end: AtomicU64::new(0),
    step: AtomicU64::new(0),
};

/// True once SIGINT, SIGTERM or SIGHUP arrived (or [`INTERRUPTED`] was set).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst) || INTERRUPT_SIGNAL.load(Ordering::SeqCst) != 0
}
