//! `deltasph reproduce drop`: the paper's Section V studies (figures 1–10) and one of our own
//! (RK4 vs symplectic for standard SPH), each figure a PNG plus the CSV behind it.
//!
//! Runs go to `OUT/runs/<name>/` (a full `deltasph run` directory each) and are skipped when a
//! completed run with the same parameters is already there, so an interrupted study resumes.
//!
//! Durations: the δ-SPH resolution study runs 12 periods (the paper's ~12); the A0/B study 3
//! periods, standard SPH at CFL = 2 6 periods and standard SPH at CFL = 0.1 (20× the steps) 1
//! period, so that the full study fits in about 12 hours on 2 cores. `--quick` divides every
//! resolution by 4 and every duration by 3 (CFL = 0.1: by 2, to end on a whole half-period).

mod draw;
mod plan;

use crate::cases::Case;
use crate::cases::registry::{CaseConfig, load};
use crate::comm::Comm;
use crate::io::config::parse_overrides;
use crate::run::{RunOptions, resume_into_on, run_case, run_case_on};
use crate::summary::Summary;
use anyhow::{Context, bail};
use draw::draw;
pub use plan::Study;
use plan::{Plan, Run, RunSpec, figure};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct ReproduceOptions {
    pub study: Study,
    pub out: PathBuf,
    pub quick: bool,
    pub figure: Option<u32>,
    pub threads: usize,
    /// List the plan (runs, done or not, estimated cost) and run nothing.
    pub dry_run: bool,
}

/// Rows of energy.csv and probes.csv a study run aims at (from the estimated step count), so that
/// a study's outputs stay small without thinning (docs/notes/README.md says how to regenerate
/// or restore them under docs/reproduction/).
pub(crate) const STUDY_ROWS: f64 = 2000.0;

/// Checkpoints per study run: an interrupted run (a stopped session, a lost machine) resumes
/// from the last one and loses at most this fraction of its time.
const STUDY_CHECKPOINTS: f64 = 24.0;

/// The configuration of a run: an energy_every that keeps ≤ ~`STUDY_ROWS` rows and a
/// checkpoint every 1/`STUDY_CHECKPOINTS` of its duration.
fn config(spec: &RunSpec, threads: usize) -> anyhow::Result<CaseConfig> {
    let mut o = parse_overrides(&spec.sets, Some(threads))?;
    let cfg = load(spec.case, &o)?;
    let steps = cfg.estimated_steps();
    let every = (steps / STUDY_ROWS).ceil().max(1.0) as i64;
    o.push(("energy_every".into(), toml::Value::Integer(every)));
    let t_end = cfg.t_end();
    o.push((
        "checkpoint_every".into(),
        toml::Value::Float(t_end / STUDY_CHECKPOINTS),
    ));
    Ok(load(spec.case, &o)?)
}

/// The parameters of a configuration without the keys that do not change a result
/// ([`NEUTRAL_KEYS`]).
fn parameters(cfg: &CaseConfig) -> Option<serde_json::Value> {
    serde_json::to_value(cfg).ok().map(without_neutral)
}

/// Keys that leave a run's results bit for bit the same (tested: thread counts in
/// tests/integration/conservation.rs, list formats in
/// crates/deltasph-core/tests/integration/simd.rs and tests/integration/three_d.rs): a finished
/// run is that run whatever they were, also one written before a key existed.
const NEUTRAL_KEYS: [&str; 2] = ["threads", "neighbour_list"];

fn without_neutral(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(o) = v.as_object_mut() {
        for k in NEUTRAL_KEYS {
            o.remove(k);
        }
    }
    v
}

/// True if `dir` holds an interrupted run of `cfg` that can continue from its checkpoint.
fn resumable(dir: &Path, cfg: &CaseConfig) -> bool {
    let Ok(ckpt) = crate::io::checkpoint::Checkpoint::read(&dir.join("checkpoint.bin")) else {
        return false;
    };
    let Ok(theirs) = CaseConfig::from_toml_str_with(&ckpt.config_toml, "checkpoint", &[]) else {
        return false;
    };
    let theirs = parameters(&theirs);
    theirs.is_some() && theirs == parameters(cfg)
}

/// True if `dir` holds a completed run of `spec`, with the particle files it asks for when
/// `particles` (a requested figure draws them). Those are not committed with the study's
/// reduced outputs: a run runs again only when a figure that draws its particles is requested.
fn done(dir: &Path, spec: &RunSpec, cfg: &CaseConfig, particles: bool) -> bool {
    completed(dir, cfg)
        && (!particles
            || ((!spec.particles_csv || dir.join("particles_final.csv").exists())
                && (0..spec.snapshots.len())
                    .all(|k| dir.join(format!("particles_snap{k:03}.csv")).exists())))
}

/// True if `dir` holds a finished run (completed or suspect) of `cfg` (any thread count).
pub(crate) fn completed(dir: &Path, cfg: &CaseConfig) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) else {
        return false;
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return false;
    };
    let theirs = without_neutral(v["parameters"].clone());
    // a suspect run finished too (its budget did not close: what figs 7-8 and 15 are about)
    (v["status"] == "completed" || v["status"] == "suspect") && parameters(cfg) == Some(theirs)
}

/// Run a study (all figures or one) and draw the figures.
pub fn reproduce(opts: &ReproduceOptions) -> anyhow::Result<Vec<PathBuf>> {
    reproduce_on(opts, None)
}

/// A run of a study: what it is, its configuration, and whether a requested figure draws its
/// particle files.
type PlannedRun = (RunSpec, CaseConfig, bool);

/// The cost of a run in particle-steps (estimated).
fn cost(c: &CaseConfig) -> f64 {
    c.estimated_particles() * c.estimated_steps()
}

/// [`reproduce`] with every run of the study on the ranks of `comm` (collective: every rank
/// calls it with the same options; None: one process). Rank 0 writes the runs' files, which are
/// those of the one-process study byte for byte, prints the progress and draws the figures.
pub fn reproduce_on(
    opts: &ReproduceOptions,
    comm: Option<Arc<dyn Comm>>,
) -> anyhow::Result<Vec<PathBuf>> {
    let root = comm.as_ref().is_none_or(|c| c.rank() == 0);
    let plan = Plan::new(opts.study, opts.quick);
    let figs = requested_figures(opts)?;
    let specs = planned_runs(&plan, &figs, opts.threads)?;
    let runs_dir = opts.out.join("runs");
    // cheapest first: an interrupted study has finished (and can commit) the most runs
    let mut todo: Vec<&PlannedRun> = specs
        .iter()
        .filter(|(s, c, p)| !done(&runs_dir.join(&s.name), s, c, *p))
        .collect();
    todo.sort_by(|a, b| cost(&a.1).total_cmp(&cost(&b.1)));
    // every rank decides from the same files: which runs resume, before any rank writes
    let resumes: Vec<bool> = todo
        .iter()
        .map(|(s, c, _)| resumable(&runs_dir.join(&s.name), c))
        .collect();
    if let Some(c) = &comm {
        c.any(false); // (a barrier)
    }
    if opts.dry_run && !root {
        return Ok(Vec::new());
    }
    if opts.dry_run {
        print_plan(&specs, &runs_dir)?;
        return Ok(Vec::new());
    }
    if root {
        std::fs::create_dir_all(&runs_dir)
            .with_context(|| format!("cannot create {}", runs_dir.display()))?;
    }
    if let Some(c) = &comm {
        c.any(false); // (the directory exists for every rank)
    }
    let say = |m: String| {
        if root {
            eprintln!("{m}");
        }
    };
    // a fold from +0 (an empty f64 sum is −0, which printed "~-0.00e0")
    let total_cost = todo.iter().fold(0.0, |a, (_, c, _)| a + cost(c));
    // a conservative first guess of the speed, replaced by the measured one
    let mut rate = 4.0e5;
    say(format!(
        "reproduce {}{}: {} runs ({} already done), ~{:.2e} particle-steps, first estimate {:.0} min{}",
        opts.study.name(),
        if opts.quick { " --quick" } else { "" },
        specs.len(),
        specs.len() - todo.len(),
        total_cost,
        total_cost / rate / 60.0,
        comm.as_ref()
            .map_or(String::new(), |c| format!(", on {} ranks", c.size()))
    ));
    let start = Instant::now();
    let mut done_cost = 0.0;
    for (k, (spec, cfg, _)) in todo.iter().enumerate() {
        say(format!(
            "[{}/{}] {}: {} {}, ~{:.0} steps; remaining ~{:.1} min",
            k + 1,
            todo.len(),
            spec.name,
            spec.case,
            spec.sets.join(" "),
            cfg.estimated_steps(),
            (total_cost - done_cost) / rate / 60.0
        ));
        let dir = runs_dir.join(&spec.name);
        let s = run_or_resume(spec, cfg, &dir, resumes[k], opts.threads, &comm, say)?;
        done_cost += cost(cfg);
        rate = done_cost / start.elapsed().as_secs_f64().max(1e-3);
        say(format!(
            "      done in {:.1} s: E_tot drift {:.2e}, Q_δ {:.3e}, E_C−E_C0 {:.2e} (× E_m0)",
            s.wall_s,
            s.e_tot_drift_over_e_m0,
            s.heat_over_e_m0("Q_delta"),
            s.e_c_change_over_e_m0
        ));
    }
    if !root {
        return Ok(Vec::new());
    }
    draw_study(opts, &plan, &figs, &runs_dir)
}

/// The figures `opts` asks for: one (`--figure N`, which the study must have) or all.
fn requested_figures(opts: &ReproduceOptions) -> anyhow::Result<Vec<u32>> {
    let all = opts.study.figures();
    Ok(match opts.figure {
        Some(f) if all.contains(&f) => vec![f],
        Some(f) => bail!(
            "no figure {f} in the {} study (allowed: {:?}; 0 is our own addition)",
            opts.study.name(),
            all
        ),
        None => all,
    })
}

/// The runs the figures `figs` read, each once, in the order the figures name them, with their
/// configurations on `threads` threads.
fn planned_runs(plan: &Plan, figs: &[u32], threads: usize) -> anyhow::Result<Vec<PlannedRun>> {
    let mut wanted: Vec<Run> = Vec::new();
    // the runs whose particle files a requested figure draws
    let mut drawn: Vec<Run> = Vec::new();
    for f in figs {
        let fig = figure(plan, *f)?;
        drawn.extend(fig.particle_runs());
        for r in fig.runs() {
            if !wanted.contains(&r) {
                wanted.push(r);
            }
        }
    }
    wanted
        .iter()
        .map(|&r| {
            let s = plan.run(r);
            let c = config(&s, threads)?;
            Ok((s, c, drawn.contains(&r)))
        })
        .collect()
}

/// `reproduce --dry-run`: each run, done or not, with its estimated cost (CSV).
/// Written through [`crate::io::print_out`]: a reader that goes away (`| head`) ends the listing
/// quietly (exit 0), never a panic.
fn print_plan(specs: &[PlannedRun], runs_dir: &Path) -> anyhow::Result<()> {
    crate::io::println_out("run,state,particles,steps,particle_steps")?;
    for (s, c, p) in specs {
        let dir = runs_dir.join(&s.name);
        let state = if done(&dir, s, c, *p) {
            "done"
        } else if resumable(&dir, c) {
            "interrupted"
        } else {
            "to do"
        };
        crate::io::println_out(&format!(
            "{},{state},{:.0},{:.0},{:.3e}",
            s.name,
            c.estimated_particles(),
            c.estimated_steps(),
            cost(c)
        ))?;
    }
    Ok(())
}

/// One run of the study into `dir`: continued from its checkpoint (`resume`, on `threads`
/// threads) or run from the start, on the ranks of `comm` if any.
fn run_or_resume(
    spec: &RunSpec,
    cfg: &CaseConfig,
    dir: &Path,
    resume: bool,
    threads: usize,
    comm: &Option<Arc<dyn Comm>>,
    say: impl Fn(String),
) -> anyhow::Result<Summary> {
    let ro = RunOptions {
        out: dir.to_path_buf(),
        quiet: true,
        particles_csv: spec.particles_csv,
        snapshot_times: spec.snapshots.clone(),
    };
    if resume {
        say(format!(
            "      resuming from {}",
            dir.join("checkpoint.bin").display()
        ));
        let threads = [("threads".to_string(), toml::Value::Integer(threads as i64))];
        resume_into_on(&ro, &threads, comm.clone())
    } else {
        match comm {
            Some(c) => run_case_on(cfg, &ro, c.clone()),
            None => run_case(cfg, &ro),
        }
    }
    .with_context(|| {
        format!(
            "run {} (the same `deltasph reproduce` command continues the study from its last \
             checkpoint)",
            spec.name
        )
    })
}

/// Draw the figures `figs` from the runs in `runs_dir` and write `reproduction_summary.md`
/// (their measured values; `--figure N` keeps the other figures' rows). Returns the files
/// written.
fn draw_study(
    opts: &ReproduceOptions,
    plan: &Plan,
    figs: &[u32],
    runs_dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let mut report = String::new();
    writeln!(
        report,
        "# {} study{}: measured values\n\n| figure | curve | final | min | max |\n|---|---|---|---|---|",
        opts.study.name(),
        if opts.quick { " (--quick)" } else { "" }
    )?;
    for &f in figs {
        written.extend(draw(f, plan, runs_dir, &opts.out, &mut report)?);
    }
    let rep = opts.out.join("reproduction_summary.md");
    // `--figure N` draws one figure: the rows of the others, from an earlier run of the same
    // study in this directory, stay (the whole study rewrites the summary)
    let report = match (opts.figure, std::fs::read_to_string(&rep)) {
        (Some(_), Ok(old)) => merge_summary(&old, &report),
        (Some(_), Err(e)) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| {
                format!(
                    "cannot read {} to keep its other figures' rows",
                    rep.display()
                )
            });
        }
        _ => report,
    };
    std::fs::write(&rep, report).with_context(|| format!("cannot write {}", rep.display()))?;
    written.push(rep);
    Ok(written)
}

/// The summary `new` with the rows of `old` whose figure `new` did not draw, figures in name
/// order (each figure's rows in the order they were written). An `old` of another study, or
/// of `--quick` against a full study, is replaced.
fn merge_summary(old: &str, new: &str) -> String {
    let header = |s: &str| s.lines().next().unwrap_or("").to_string();
    if header(old) != header(new) {
        return new.to_string();
    }
    // the table's rows: the lines after its `|---|` line
    let rows = |s: &str| -> Vec<(String, String)> {
        s.lines()
            .skip_while(|l| !l.starts_with("|---"))
            .skip(1)
            .filter(|l| l.starts_with('|'))
            .map(|l| {
                let fig = l.split('|').nth(1).unwrap_or("").trim().to_string();
                (fig, l.to_string())
            })
            .collect()
    };
    let fresh = rows(new);
    let drawn: std::collections::BTreeSet<&str> = fresh.iter().map(|(f, _)| f.as_str()).collect();
    let mut all: Vec<(String, String)> = rows(old)
        .into_iter()
        .filter(|(f, _)| !drawn.contains(f.as_str()))
        .collect();
    all.extend(fresh.iter().cloned());
    all.sort_by(|a, b| a.0.cmp(&b.0)); // stable: a figure's rows keep their order
    let mut out = String::new();
    for l in new.lines() {
        out.push_str(l);
        out.push('\n');
        if l.starts_with("|---") {
            break;
        }
    }
    for (_, l) in all {
        out.push_str(&l);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::plan::Res;
    use super::*;

    /// A run finished before `neighbour_list` existed (its summary.json lacks the key), or
    /// with another list format or thread count, is done: those keys do not change a result.
    /// Any other parameter does.
    #[test]
    fn a_finished_run_is_done_whatever_its_list_format_and_threads() {
        let cfg = load("patch_impact", &[]).unwrap();
        let dir = std::env::temp_dir().join(format!("deltasph-neutral-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let ours = serde_json::to_value(&cfg).unwrap();
        let write = |edit: &dyn Fn(&mut serde_json::Map<String, serde_json::Value>)| {
            let mut p = ours.clone();
            edit(p.as_object_mut().unwrap());
            let summary = serde_json::json!({"status": "completed", "parameters": p});
            std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
        };
        assert!(ours.get("neighbour_list").is_some());
        write(&|p| {
            p.remove("neighbour_list");
        });
        assert!(completed(&dir, &cfg), "written before the key existed");
        write(&|p| {
            p.insert("neighbour_list".into(), "compact".into());
            p.insert("threads".into(), 7.into());
        });
        assert!(
            completed(&dir, &cfg),
            "another list format and thread count"
        );
        write(&|p| {
            p.insert("cfl".into(), 0.123.into());
        });
        assert!(!completed(&dir, &cfg), "another CFL is another run");
        write(&|p| {
            p.remove("cfl");
        });
        assert!(
            !completed(&dir, &cfg),
            "a run without a physics key is not this one"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A finished impact run at the middle resolution (which also writes the Fig. 11
    /// snapshots) counts as done for the figures that read only its energy.csv: the study's
    /// committed reduced outputs must not make `--figure 12` (or 13, 15) run it again.
    #[test]
    fn a_run_without_its_particle_files_is_done_unless_a_requested_figure_draws_them() {
        let plan = Plan::new(Study::Impact, true);
        let run = Run::IDelta(Res::Mid);
        let spec = plan.run(run);
        assert!(
            !spec.snapshots.is_empty(),
            "the middle δ-SPH impact writes snapshots"
        );
        let cfg = config(&spec, 1).unwrap();
        let dir = std::env::temp_dir().join(format!("deltasph-done-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        assert!(!done(&dir, &spec, &cfg, false), "no summary.json: not done");
        let summary = serde_json::json!({"status": "completed", "parameters": parameters(&cfg)});
        std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
        assert!(done(&dir, &spec, &cfg, false));
        assert!(!done(&dir, &spec, &cfg, true), "its snapshots are missing");
        for k in 0..spec.snapshots.len() {
            std::fs::write(dir.join(format!("particles_snap{k:03}.csv")), "x\n").unwrap();
        }
        assert!(done(&dir, &spec, &cfg, true));
        // which figures draw the particles of which runs
        assert!(figure(&plan, 11).unwrap().particle_runs().contains(&run));
        for f in [12, 13, 14, 15] {
            assert!(
                figure(&plan, f).unwrap().particle_runs().is_empty(),
                "fig {f}"
            );
        }
        let drop = Plan::new(Study::Drop, true);
        assert_eq!(
            figure(&drop, 1).unwrap().particle_runs(),
            vec![Run::Delta(Res::Mid)]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `--figure N` replaces figure N's rows and keeps the others; another study's summary is
    /// replaced whole.
    #[test]
    fn drawing_one_figure_keeps_the_other_figures_rows() {
        let head = "# impact study: measured values\n\n| figure | curve | final | min | max |\n|---|---|---|---|---|\n";
        let old = format!(
            "{head}| fig12_a | L = 50 | 1 | | |\n| fig12_a | L = 100 | 2 | | |\n| fig15_b | L = 50 | 3 | | |\n| fig16_c | L = 50 | 4 | | |\n"
        );
        let new = format!("{head}| fig15_b | L = 50 | 5 | | |\n| fig15_b | L = 100 | 6 | | |\n");
        let merged = merge_summary(&old, &new);
        assert_eq!(
            merged,
            format!(
                "{head}| fig12_a | L = 50 | 1 | | |\n| fig12_a | L = 100 | 2 | | |\n| fig15_b | L = 50 | 5 | | |\n| fig15_b | L = 100 | 6 | | |\n| fig16_c | L = 50 | 4 | | |\n"
            )
        );
        let quick = new.replace("study:", "study (--quick):");
        assert_eq!(merge_summary(&old, &quick), quick);
        assert_eq!(
            merge_summary(&merged, &new),
            merged,
            "drawing again changes nothing"
        );
    }
}
