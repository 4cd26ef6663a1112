//! Command-line interface: raw arguments become a validated configuration here, once.

use crate::cases::registry::{CaseConfig, builtin_cases, describe_keys, load};
use crate::io::config::parse_overrides;
use crate::io::{eprint_line, print_out, println_out};
use crate::plot::plot_run;
use crate::reproduce::{ReproduceOptions, Study, reproduce_on};
use crate::run::{RunOptions, VERSION, run_case};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "deltasph", version = VERSION, about = "δ-SPH solver with an exact energy budget")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a case (a built-in name or a TOML case file) and write energy.csv, probes.csv and
    /// summary.json into the output directory.
    Run {
        /// Built-in case name (see `deltasph cases`) or path to a TOML case file.
        #[arg(default_value = "oscillating_drop")]
        case: String,
        /// Output directory (default: results/CASE).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a configuration key, e.g. --set resolution=40 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Worker threads (0 = all cores); same as --set threads=N.
        #[arg(long)]
        threads: Option<usize>,
        /// Print the fully resolved configuration as TOML and exit.
        #[arg(long)]
        print_config: bool,
        /// No progress output.
        #[arg(long, short)]
        quiet: bool,
        /// Replace a previous run in the output directory (removes only what deltasph wrote
        /// there; a directory holding anything else is always refused).
        #[arg(long)]
        force: bool,
        /// Check the case and print what the run would be (particles, first Δt, steps,
        /// estimated wall time and memory); run nothing, write nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// List the built-in cases (with --keys: every key of each, its default and meaning).
    Cases {
        /// Also list every key with its default and the values it allows.
        #[arg(long)]
        keys: bool,
        /// Only this case.
        case: Option<String>,
    },
    /// Phase timings of the δ-SPH oscillating drop: neighbour search, frozen-diffusion pass,
    /// stage pass, whole RK4 step.
    Bench {
        /// R/Δx of the drop.
        #[arg(long, default_value_t = 100)]
        resolution: u32,
        /// Repetitions of each phase (after a 5-step warm-up).
        #[arg(long, default_value_t = 20)]
        steps: usize,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// 2 (the paper's drop) or 3 (the 3D drop).
        #[arg(long, default_value_t = 2)]
        dimension: usize,
        /// Compare N virtual ranks × 1 thread (the distributed solver on threads of this
        /// process) with 1 process × N threads, whole RK4 steps of the 2D drop.
        #[arg(long)]
        ranks: Option<usize>,
    },
    /// Continue a run from DIR/checkpoint.bin (written by `checkpoint_every` or on Ctrl-C).
    Resume {
        /// The output directory of the run.
        dir: PathBuf,
        /// No progress output.
        #[arg(long, short)]
        quiet: bool,
        /// Extend the run: --set t_end=… or --set periods=… (only these and threads).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Worker threads (the result does not depend on them).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Reproduce the paper's studies: `drop` (Sec. V, figures 1–10; 0 = RK4 vs symplectic) or
    /// `impact` (Sec. VI, figures 11–16; 0 = the aspect-ratio study).
    Reproduce {
        /// Which study: `drop` or `impact` (the paper's), `drop3d` or `impact3d` (our 3D extension).
        study: String,
        /// Resolutions / 4 and durations / 3: minutes instead of hours.
        #[arg(long)]
        quick: bool,
        /// Output directory (default: results/reproduce_STUDY, or results/reproduce_STUDY_quick with --quick).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Only this figure's study (drop: 0–10, impact: 0 and 11–16).
        #[arg(long)]
        figure: Option<u32>,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// List the runs (done or to do, estimated cost) and run nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// Validate the gravity cases with walls against their references (hydrostatic tank,
    /// standing wave, dam break, dam break against a wall): a figure and a CSV per case and
    /// validation_summary.md.
    Validate {
        /// Low resolutions: about a minute instead of tens of minutes.
        #[arg(long)]
        quick: bool,
        /// Only this case.
        #[arg(long)]
        case: Option<String>,
        /// Output directory (default: results/validate, or results/validate_quick).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Draw the figures of a run directory (energy budget, probes) into DIR/figures.
    Plot {
        /// A directory written by `deltasph run`.
        dir: PathBuf,
    },
}

/// Run the CLI; returns the process exit code.
pub fn main_with(cli: Cli) -> anyhow::Result<()> {
    refuse_under_launcher(&cli.command)?;
    // every command's thread count, by one check (a case file's `threads` and `resume --set
    // threads=` by the same one, once the configuration is known)
    if let Some(t) = threads_flag(&cli.command) {
        crate::run::check_threads(t)?;
    }
    match cli.command {
        Command::Cases { keys, case } => list_cases(keys, case.as_deref()),
        Command::Run {
            case,
            out,
            set,
            threads,
            print_config,
            quiet,
            force,
            dry_run,
        } => {
            let overrides = parse_overrides(&set, threads)?;
            let cfg = load(&case, &overrides)?;
            if print_config {
                return print_config_of(&cfg);
            }
            crate::run::check_threads(cfg.numerics().threads)?;
            let pre = crate::run::preflight(&cfg)?;
            if dry_run {
                return print_dry_run(&pre);
            }
            let out = out.unwrap_or_else(|| default_out(&cfg));
            run_and_plot(&cfg, &out, quiet, force, Signals::Take)
        }
        Command::Reproduce {
            study,
            quick,
            out,
            figure,
            threads,
            dry_run,
        } => reproduce_study(&study, quick, out, figure, threads, dry_run),
        Command::Validate {
            quick,
            case,
            out,
            threads,
        } => validate_cases(quick, case, out, threads),
        Command::Resume {
            dir,
            quiet,
            set,
            threads,
        } => {
            crate::io::rundir::check_dir_arg("resume", &dir)?;
            resume_and_plot(&dir, quiet, &parse_overrides(&set, threads)?, Signals::Take)
        }
        Command::Bench {
            resolution,
            steps,
            threads,
            json,
            dimension,
            ranks,
        } => bench_and_print(resolution, steps, threads, json, dimension, ranks),
        Command::Plot { dir } => {
            crate::io::rundir::check_dir_arg("plot", &dir)?;
            for f in plot_run(&dir)? {
                println_out(&format!("wrote {}", f.display()))?;
            }
            Ok(())
        }
    }
}

/// Who takes SIGINT, SIGTERM and SIGHUP during a run: the command line ([`Signals::Take`]:
/// run/signals.rs), or a library caller that handles them itself ([`Signals::Caller`]: it stops
/// the run by [`crate::run::INTERRUPTED`], with the checkpoint and summary of the command's first
/// SIGINT).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signals {
    Take,
    Caller,
}

/// The output directory of a run of `cfg` without `--out`: results/CASE.
pub fn default_out(cfg: &CaseConfig) -> PathBuf {
    PathBuf::from("results").join(cfg.name())
}

/// `deltasph run CASE --out OUT --set …` for a caller that is not the command line (the Python
/// package, python/): `cfg` as [`load`] reads it, then the command's checks (an MPI launcher,
/// the threads, the pre-flight), its run into `out` (`force`: replace a previous run) and its
/// figures: the same files and bits. Errors are the command's: the pre-flight's refusal, a
/// diverged run (its summary written), a suspect result ([`crate::run::SuspectRun`]). The
/// caller takes the signals: it stops the run by setting [`crate::run::INTERRUPTED`], and
/// clears it before the next run.
pub fn run_configured(
    cfg: &CaseConfig,
    out: &Path,
    quiet: bool,
    force: bool,
) -> anyhow::Result<()> {
    check_launcher(true)?;
    crate::run::check_threads(cfg.numerics().threads)?;
    crate::run::preflight(cfg)?;
    run_and_plot(cfg, out, quiet, force, Signals::Caller)
}

/// `deltasph resume DIR --set …` for a caller that is not the command line (the Python package):
/// the command's checks, run and figures, the signals taken by the caller as in
/// [`run_configured`].
pub fn resume_configured(
    dir: &Path,
    quiet: bool,
    overrides: &[(String, toml::Value)],
) -> anyhow::Result<()> {
    check_launcher(true)?;
    resume_and_plot(dir, quiet, overrides, Signals::Caller)
}

/// P copies of a one-process command under mpirun would each run the whole case into the same
/// directory: only `run`, `resume` and `reproduce` (built with the `mpi` feature) run as ranks
/// of one run.
fn refuse_under_launcher(command: &Command) -> anyhow::Result<()> {
    // (`run --print-config` and `run --dry-run` print once, from the first rank)
    check_launcher(matches!(
        command,
        Command::Run { .. } | Command::Resume { .. } | Command::Reproduce { .. }
    ))
}

/// Under an MPI launcher with several ranks: refuse a binary without the `mpi` feature, and a
/// command that does not run as ranks of one run (`distributed_run` false).
fn check_launcher(distributed_run: bool) -> anyhow::Result<()> {
    let Some(n) = crate::comm::launcher_ranks().filter(|&n| n > 1) else {
        return Ok(());
    };
    if !cfg!(feature = "mpi") {
        anyhow::bail!(
            "started by an MPI launcher with {n} ranks, but this deltasph was built without \
             the `mpi` feature (it would run the case {n} times into one directory): run it \
             without mpirun (threads: --threads), or build it with `cargo build --release \
             --features mpi` (Open MPI: libopenmpi-dev openmpi-bin libclang-dev)"
        );
    }
    if !distributed_run {
        anyhow::bail!(
            "started by an MPI launcher with {n} ranks: only `deltasph run`, `deltasph \
             resume` and `deltasph reproduce` run as ranks; run this command without mpirun"
        );
    }
    Ok(())
}

/// `deltasph cases [--keys] [CASE]`: the built-in cases (or `case`) with what each is, and with
/// `keys` every key with its default and what it allows.
fn list_cases(keys: bool, case: Option<&str>) -> anyhow::Result<()> {
    let tank = <crate::cases::registry::TankConfig as crate::io::config::CaseSettings>::NAME;
    let names: Vec<&str> = match case {
        Some(c) => vec![c],
        // (the tank of a case file last: it runs from a file)
        None => builtin_cases()
            .iter()
            .map(|(n, _)| *n)
            .chain([tank])
            .collect(),
    };
    for name in names {
        let desc = builtin_cases()
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, d)| *d)
            .or((name == tank).then_some(crate::cases::registry::TANK_DESCRIPTION))
            .unwrap_or("");
        if !keys {
            if desc.is_empty() {
                describe_keys(name)?; // the error names the case
            }
            println_out(&format!("{name:<20} {desc}"))?;
            continue;
        }
        let mut text = format!("{name}: {desc}\n");
        for (k, default, allowed) in describe_keys(name)? {
            text.push_str(&format!("  {k:<18} {default:<24} {allowed}\n"));
        }
        print_out(&format!("{text}\n"))?;
    }
    Ok(())
}

/// `run --print-config`: the resolved configuration, every unset key as a comment (under
/// mpirun: one copy, from the first rank).
fn print_config_of(cfg: &CaseConfig) -> anyhow::Result<()> {
    if crate::comm::launcher_rank() != 0 {
        return Ok(());
    }
    let mut text = cfg.to_toml();
    if let Some(n) = crate::comm::launcher_ranks().filter(|&n| n > 1) {
        text.push_str(&format!(
            "# ranks = {n}  (this mpirun's; not a case key: summary.json records it)\n"
        ));
    }
    // every key, the unset ones as comments (a key the resolved configuration sets is not)
    let set: toml::Table = toml::from_str(&cfg.to_toml()).unwrap_or_default();
    for (k, default, allowed) in describe_keys(cfg.name())? {
        if default == "unset" && !set.contains_key(&k) {
            text.push_str(&format!("# {k} = …  (unset; allowed: {allowed})\n"));
        }
    }
    print_out(&text)
}

/// The `--threads` of a command, if it has one.
fn threads_flag(command: &Command) -> Option<usize> {
    match command {
        Command::Run { threads, .. } | Command::Resume { threads, .. } => *threads,
        Command::Bench { threads, .. }
        | Command::Reproduce { threads, .. }
        | Command::Validate { threads, .. } => Some(*threads),
        Command::Cases { .. } | Command::Plot { .. } => None,
    }
}

/// `run --dry-run`: what the run would be (under mpirun: from the first rank, with the ranks'
/// share).
fn print_dry_run(pre: &crate::run::Preflight) -> anyhow::Result<()> {
    if crate::comm::launcher_rank() != 0 {
        return Ok(());
    }
    let mut text = pre.report();
    if let Some(n) = crate::comm::launcher_ranks().filter(|&n| n > 1) {
        text.push_str(&format!(
            "ranks: {n} (≈ {:.0} owned particles per rank, plus a halo of up to 6 cell rows on \
             each side of its slab)\n",
            pre.particles as f64 / n as f64
        ));
    }
    print_out(&text)
}

/// `deltasph run`: run `cfg` into `out` (a new run directory; `force`: replace a previous run),
/// then draw its figures; a suspect result is an error (the exit code 3).
fn run_and_plot(
    cfg: &CaseConfig,
    out: &Path,
    quiet: bool,
    force: bool,
    signals: Signals,
) -> anyhow::Result<()> {
    // under mpirun (the `mpi` feature): this process is one rank of the run
    let comm = distributed_comm()?;
    let root = comm.as_ref().is_none_or(|c| c.rank() == 0);
    crate::run::on_root(
        comm.as_deref(),
        || format!("prepare {}", out.display()),
        || crate::io::rundir::prepare_new(out, force),
    )?;
    let opts = RunOptions {
        out: out.to_path_buf(),
        quiet,
        particles_csv: false,
        snapshot_times: Vec::new(),
    };
    if signals == Signals::Take {
        install_interrupt_handler();
    }
    let result = match comm {
        Some(c) => crate::run::run_case_on(cfg, &opts, c),
        None => run_case(cfg, &opts),
    };
    if !root {
        return result.map(|_| ());
    }
    // figures of whatever was computed, also for a diverged run (not after an error that left
    // no summary: its message is the one that matters)
    let figures = if out.join("summary.json").exists() {
        plot_run(out)
    } else {
        Ok(Vec::new())
    };
    let figures = match figures {
        Ok(files) => {
            if !quiet {
                for f in files {
                    eprint_line(&format!("wrote {}", f.display()));
                }
            }
            Ok(())
        }
        Err(e) => Err(e),
    };
    finish_with_figures(result, figures, out)
}

/// How `run` and `resume` end once the run has: a suspect result exits with 3 (any figure
/// failure is a warning beside it); a figure that could not be written is an error (exit 1:
/// the results are on disk, the figures are not, and a batch script must not read it as
/// success).
fn finish_with_figures(
    result: anyhow::Result<crate::run::Summary>,
    figures: anyhow::Result<()>,
    out: &Path,
) -> anyhow::Result<()> {
    let s = match result {
        Ok(s) => s,
        // (a run that failed: its error is the one that matters, the figures' a warning)
        Err(e) => {
            if let Err(f) = figures {
                eprint_line(&format!("warning: no figures: {f:#}"));
            }
            return Err(e);
        }
    };
    match figures {
        Err(e) if s.status == "suspect" => {
            eprint_line(&format!("warning: no figures: {e:#}"));
            suspect_is_an_error(&s, out)
        }
        Err(e) => Err(e.context(format!(
            "the run in {} ended ({}, summary.json), but its figures could not be written; \
             redraw them with `deltasph plot {}`",
            out.display(),
            s.status,
            out.display()
        ))),
        Ok(()) => suspect_is_an_error(&s, out),
    }
}

/// A run (or a resumed run) whose result is `suspect` is an error (the exit code 3), for `run`
/// and `resume` alike.
fn suspect_is_an_error(s: &crate::run::Summary, out: &Path) -> anyhow::Result<()> {
    if s.status == "suspect" {
        return Err(crate::run::SuspectRun(format!(
            "the result in {} is suspect (status \"suspect\" in summary.json, see the warning \
             above)",
            out.display()
        ))
        .into());
    }
    Ok(())
}

/// `deltasph reproduce STUDY`: run what the study (or its figure `figure`) still needs, on the
/// ranks of an MPI launch if any, and draw its figures into `out` (default
/// results/reproduce_STUDY[_quick]).
fn reproduce_study(
    study: &str,
    quick: bool,
    out: Option<PathBuf>,
    figure: Option<u32>,
    threads: usize,
    dry_run: bool,
) -> anyhow::Result<()> {
    let study = Study::parse(study)?;
    if let Some(o) = &out {
        crate::io::rundir::check_dir_arg("--out", o)?;
    }
    let out = out.unwrap_or_else(|| {
        PathBuf::from("results").join(format!(
            "reproduce_{}{}",
            study.name(),
            if quick { "_quick" } else { "" }
        ))
    });
    let opts = ReproduceOptions {
        study,
        out,
        quick,
        figure,
        threads,
        dry_run,
    };
    install_interrupt_handler();
    // under mpirun (the `mpi` feature) every run of the study on the ranks
    let comm = distributed_comm()?;
    for f in reproduce_on(&opts, comm)? {
        println_out(&format!("wrote {}", f.display()))?;
    }
    Ok(())
}

/// `deltasph validate`: the wall cases against their references (or `case` alone), into `out`
/// (default results/validate[_quick]).
fn validate_cases(
    quick: bool,
    case: Option<String>,
    out: Option<PathBuf>,
    threads: usize,
) -> anyhow::Result<()> {
    if let Some(o) = &out {
        crate::io::rundir::check_dir_arg("--out", o)?;
    }
    let out = out.unwrap_or_else(|| {
        PathBuf::from("results").join(if quick { "validate_quick" } else { "validate" })
    });
    let opts = crate::validate::ValidateOptions {
        out,
        quick,
        case,
        threads,
    };
    install_interrupt_handler();
    let (files, failure) = crate::validate::validate(&opts)?;
    for f in files {
        println_out(&format!("wrote {}", f.display()))?;
    }
    // a failed check is the command's failure (exit code 1), after its files are written
    match failure {
        Some(f) => Err(f.into()),
        None => Ok(()),
    }
}

/// `deltasph resume DIR`: continue the run in `dir` (with `overrides` of its duration or
/// threads), then draw its figures.
fn resume_and_plot(
    dir: &Path,
    quiet: bool,
    overrides: &[(String, toml::Value)],
    signals: Signals,
) -> anyhow::Result<()> {
    if signals == Signals::Take {
        install_interrupt_handler();
    }
    // under mpirun (the `mpi` feature): this process is one rank of the resumed run
    let comm = distributed_comm()?;
    let root = comm.as_ref().is_none_or(|c| c.rank() == 0);
    let result = crate::run::resume_on(dir, quiet, overrides, comm);
    if !root {
        return result.map(|_| ());
    }
    let figures = if dir.join("summary.json").exists() {
        plot_run(dir).map(|_| ())
    } else {
        Ok(())
    };
    finish_with_figures(result, figures, dir)
}

/// `deltasph bench`: the phase timings (or, with `ranks`, N virtual ranks against N threads),
/// as a table or JSON.
fn bench_and_print(
    resolution: u32,
    steps: usize,
    threads: usize,
    json: bool,
    dimension: usize,
    ranks: Option<usize>,
) -> anyhow::Result<()> {
    if steps == 0 {
        // (0 repetitions would time nothing and print zeros as if measured)
        anyhow::bail!("--steps 0: allowed an integer ≥ 1 (repetitions of each phase)");
    }
    let max = if dimension == 3 { 400 } else { 4000 };
    if !(2..=max).contains(&resolution) {
        anyhow::bail!("--resolution {resolution}: allowed an integer in [2, {max}]");
    }
    if let Some(n) = ranks {
        if !(1..=64).contains(&n) || dimension != 2 {
            anyhow::bail!("--ranks {n}: allowed an integer in [1, 64], with --dimension 2");
        }
        let r = crate::bench::bench_ranks(resolution, steps, n)?;
        return if json {
            println_out(&serde_json::to_string_pretty(&r)?)
        } else {
            print_out(&r.table())
        };
    }
    let r = crate::bench::bench(resolution, steps, threads, dimension)?;
    if json {
        println_out(&serde_json::to_string_pretty(&r)?)
    } else {
        print_out(&r.table())
    }
}

/// SIGINT (Ctrl-C), SIGTERM and SIGHUP (what batch schedulers send): the run finishes its step,
/// writes a checkpoint and an "interrupted" summary, and exits with 128 + the signal; a second
/// signal is absorbed, a third exits at once once no checkpoint is half-written
/// (run/signals.rs).
fn install_interrupt_handler() {
    crate::run::signals::install();
}

/// The communicator of this process when an MPI launcher started it with several ranks (and
/// the binary has the `mpi` feature); None for a one-process run.
fn distributed_comm() -> anyhow::Result<Option<std::sync::Arc<dyn crate::comm::Comm>>> {
    if crate::comm::launcher_ranks().is_none_or(|n| n <= 1) {
        return Ok(None);
    }
    #[cfg(feature = "mpi")]
    {
        let world = crate::comm::mpi_world()
            .ok_or_else(|| anyhow::anyhow!("MPI could not be initialized"))?;
        Ok(Some(std::sync::Arc::new(world)))
    }
    #[cfg(not(feature = "mpi"))]
    {
        anyhow::bail!("this deltasph was built without the `mpi` feature")
    }
}
