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

use crate::cases::Case;
use crate::cases::patch_impact::energy_loss_ratio;
use crate::io::config::{CaseConfig, load, parse_overrides};
use crate::plot::{
    COLORS, FieldPanel, ParticlePanel, Series, Table, field_panels, line_chart, particle_panels,
};
use crate::run::{RunOptions, Summary, resume_into, run_case};
use anyhow::{Context, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One run of a study.
#[derive(Clone, Debug)]
struct RunSpec {
    name: String,
    case: &'static str,
    sets: Vec<String>,
    particles_csv: bool,
    snapshots: Vec<f64>,
}

/// Which of the paper's studies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Study {
    /// Sec. V: the oscillating drop, figures 1–10 (+ RK4 vs symplectic).
    Drop,
    /// Sec. VI: the impact of two patches, figures 11–16 (+ the aspect-ratio study).
    Impact,
    /// Our 3D extension of Sec. V: figures 2, 3 and 5 for the 3D drop.
    Drop3d,
    /// Our 3D extension of Sec. VI: figures 12 and 13 for the impact of two cubes.
    Impact3d,
}

impl Study {
    pub fn parse(s: &str) -> anyhow::Result<Self> {
        match s {
            "drop" => Ok(Study::Drop),
            "impact" => Ok(Study::Impact),
            "drop3d" => Ok(Study::Drop3d),
            "impact3d" => Ok(Study::Impact3d),
            other => bail!("unknown study `{other}` (allowed: drop, impact, drop3d, impact3d)"),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Study::Drop => "drop",
            Study::Impact => "impact",
            Study::Drop3d => "drop3d",
            Study::Impact3d => "impact3d",
        }
    }

    /// The 2D study whose figures a 3D study redraws.
    fn plane(self) -> Study {
        match self {
            Study::Drop | Study::Drop3d => Study::Drop,
            Study::Impact | Study::Impact3d => Study::Impact,
        }
    }

    fn is_3d(self) -> bool {
        matches!(self, Study::Drop3d | Study::Impact3d)
    }

    /// The figure ids of the study (0 is our own addition).
    pub fn figures(self) -> Vec<u32> {
        match self {
            Study::Drop => (0..=10).collect(),
            Study::Impact => std::iter::once(0).chain(11..=16).collect(),
            Study::Drop3d => vec![2, 3, 5],
            Study::Impact3d => vec![12, 13],
        }
    }
}

/// Instants (in L/U) of the impact's pressure snapshots (Fig. 11).
const IMPACT_SNAPSHOTS: [f64; 4] = [0.02, 0.1, 0.4, 1.5];

/// One of the three resolutions of a study (R/Δx or L/Δx = 50, 100, 200, or the quick /4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Res {
    Lo,
    Mid,
    Hi,
}

impl Res {
    fn index(self) -> usize {
        self as usize
    }

    fn label(self) -> &'static str {
        ["lo", "mid", "hi"][self.index()]
    }
}

/// A0/B of the elongation study (Fig. 4; A0/B = 1 is the resolution study's finest run).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Elongation {
    Half,
    ThreeHalves,
    Two,
}

impl Elongation {
    fn label(self) -> &'static str {
        match self {
            Elongation::Half => "0.5",
            Elongation::ThreeHalves => "1.5",
            Elongation::Two => "2",
        }
    }
}

/// L/H of our aspect-ratio study (L/H = 1 is the δ-SPH impact at the middle resolution).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Aspect {
    Half,
    Two,
}

impl Aspect {
    fn value(self) -> f64 {
        match self {
            Aspect::Half => 0.5,
            Aspect::Two => 2.0,
        }
    }

    fn label(self) -> &'static str {
        match self {
            Aspect::Half => "0.5",
            Aspect::Two => "2",
        }
    }
}

/// One run of a study, by what it is; its directory is `runs/NAME` ([`Run::name`]: `delta_hi`,
/// `elong_0.5`, `istd_mid`, …). A figure names its runs by these values, so a misspelt run
/// does not compile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Run {
    /// δ-SPH, A0/B = 1: the resolution study (12 periods).
    Delta(Res),
    /// δ-SPH at the finest resolution, other A0/B (3 periods).
    Elong(Elongation),
    /// Standard SPH at CFL = 2 (6 periods).
    Std2(Res),
    /// Standard SPH at CFL = 0.1 (1 period), RK4 and the symplectic scheme.
    Std01(Res),
    Sym01(Res),
    /// The impact to tU/L = 3, L/H = 1, Ma = 0.01: δ-SPH, standard SPH (CFL 0.1), α-SPH.
    IDelta(Res),
    IStd(Res),
    IAlpha(Res),
    /// Our aspect-ratio study: δ-SPH at the middle resolution, another L/H.
    IAspect(Aspect),
}

impl Run {
    /// The run's directory under `runs/` (the names of the committed studies).
    fn name(self) -> String {
        let (kind, which) = match self {
            Run::Delta(r) => ("delta", r.label()),
            Run::Elong(e) => ("elong", e.label()),
            Run::Std2(r) => ("std2", r.label()),
            Run::Std01(r) => ("std01", r.label()),
            Run::Sym01(r) => ("sym01", r.label()),
            Run::IDelta(r) => ("idelta", r.label()),
            Run::IStd(r) => ("istd", r.label()),
            Run::IAlpha(r) => ("ialpha", r.label()),
            Run::IAspect(a) => ("iaspect", a.label()),
        };
        format!("{kind}_{which}")
    }
}

/// The plan of a study.
struct Plan {
    study: Study,
    quick: bool,
    /// The three resolutions (R/Δx or L/Δx: 50, 100, 200 or the quick /4).
    res: [u32; 3],
}

impl Plan {
    fn new(study: Study, quick: bool) -> Self {
        // 3D: N grows as the cube of the resolution (R/Δx = 30: 113k particles)
        let res = match (study.is_3d(), quick) {
            (false, true) => [12, 25, 50],
            (false, false) => [50, 100, 200],
            (true, true) => [6, 8, 10],
            (true, false) => [10, 20, 30],
        };
        Self { study, quick, res }
    }

    /// The duration in periods, full and `--quick` (a third, but whole half-periods: E_C
    /// oscillates with period T/2, so its growth is read at multiples of T/2).
    fn periods(&self, full: f64, quick: f64) -> String {
        let p = match (self.study.is_3d(), self.quick) {
            (false, false) => full,
            (false, true) => quick,
            // 3D: 3 periods (1 with --quick)
            (true, false) => 3.0,
            (true, true) => 1.0,
        };
        format!("periods={p}")
    }

    fn run(&self, run: Run) -> RunSpec {
        let r = |k: Res| format!("resolution={}", self.res[k.index()]);
        let mut sets: Vec<String> = Vec::new();
        let mut particles_csv = false;
        let mut snapshots = Vec::new();
        let mut case = "oscillating_drop";
        match run {
            Run::Delta(k) => {
                sets.extend([r(k), "scheme=delta".into(), self.periods(12.0, 4.0)]);
                particles_csv = k == Res::Mid;
            }
            Run::Elong(e) => {
                sets.extend([
                    r(Res::Hi),
                    "scheme=delta".into(),
                    format!("A0={}", e.label()),
                    self.periods(3.0, 1.0),
                ]);
            }
            Run::Std2(k) => {
                sets.extend([r(k), "scheme=standard".into(), "cfl=2".into()]);
                sets.push(self.periods(6.0, 2.0));
            }
            Run::Std01(k) | Run::Sym01(k) => {
                sets.extend([r(k), "scheme=standard".into(), "cfl=0.1".into()]);
                sets.push(self.periods(1.0, 0.5));
                if matches!(run, Run::Sym01(_)) {
                    sets.push("integrator=symplectic".into());
                }
            }
            Run::IDelta(k) | Run::IStd(k) | Run::IAlpha(k) => {
                case = "patch_impact";
                let scheme = match run {
                    Run::IDelta(_) => "delta",
                    Run::IStd(_) => "standard",
                    _ => "alpha",
                };
                sets.extend([r(k), format!("scheme={scheme}"), "t_end=3".into()]);
                // standard SPH at CFL 0.1, as the paper's drop: at the default 0.5 its
                // particle-scale pressure noise is damped by RK4 itself (E_tot −9% by tU/L = 3 at
                // L/Δx = 25, −8.5% at 100), which hides the E_m → E_C transfer of Fig. 15; at
                // 0.1 E_tot closes to 5e-5 and the lost E_m is found in E_C, as the paper says
                if scheme == "standard" {
                    sets.push("cfl=0.1".into());
                }
                if k == Res::Mid && scheme != "alpha" {
                    snapshots = IMPACT_SNAPSHOTS.to_vec();
                }
            }
            Run::IAspect(a) => {
                case = "patch_impact";
                sets.extend([r(Res::Mid), "scheme=delta".into(), "t_end=3".into()]);
                sets.push(format!("H={}", 1.0 / a.value()));
            }
        }
        if self.study.is_3d() {
            case = match case {
                "oscillating_drop" => "oscillating_drop_3d",
                _ => "patch_impact_3d",
            };
            // the impact of cubes to tU/L = 3 (1 with --quick)
            if self.quick && case == "patch_impact_3d" {
                sets.retain(|s| s != "t_end=3");
                sets.push("t_end=1".into());
            }
            snapshots.clear();
            particles_csv = false;
        }
        RunSpec {
            name: run.name(),
            case,
            sets,
            particles_csv,
            snapshots,
        }
    }
}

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

/// Rows of energy.csv and probes.csv a study run aims at (from the estimated step count; the
/// outputs are committed under docs/reproduction/, so they stay small without thinning).
pub(crate) const STUDY_ROWS: f64 = 2000.0;

/// Checkpoints per study run: an interrupted run (a stopped session, a lost machine) resumes
/// from the last one and loses at most this fraction of its time.
const STUDY_CHECKPOINTS: f64 = 24.0;

/// The configuration of a run: an energy_every that keeps ≤ ~`STUDY_ROWS` rows and a
/// checkpoint every 1/`STUDY_CHECKPOINTS` of its duration.
fn config(spec: &RunSpec, threads: usize) -> anyhow::Result<CaseConfig> {
    let mut o = parse_overrides(&spec.sets, Some(threads))?;
    let cfg = load(spec.case, &o)?;
    let steps = estimated_steps(&cfg);
    let every = (steps / STUDY_ROWS).ceil().max(1.0) as i64;
    o.push(("energy_every".into(), toml::Value::Integer(every)));
    let t_end = crate::run::preflight_t_end(&cfg)?;
    o.push((
        "checkpoint_every".into(),
        toml::Value::Float(t_end / STUDY_CHECKPOINTS),
    ));
    Ok(load(spec.case, &o)?)
}

/// The parameters of a configuration without its thread count (which does not change a result).
fn parameters(cfg: &CaseConfig) -> Option<serde_json::Value> {
    serde_json::to_value(cfg).ok().map(without_threads)
}

fn without_threads(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(o) = v.as_object_mut() {
        o.remove("threads");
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

/// Steps of a run, estimated from the CFL bound at the initial velocity scale.
pub(crate) fn estimated_steps(cfg: &CaseConfig) -> f64 {
    crate::io::config::with_case!(cfg, |c| Case::estimated_steps(c))
}

/// Particles of a run, estimated from its configuration (before allocating anything).
pub(crate) fn estimated_particles(cfg: &CaseConfig) -> f64 {
    crate::io::config::with_case!(cfg, |c| Case::estimated_particles(c))
}

/// True if `dir` holds a completed run of `spec` with the particle files it asks for (those are
/// not committed with the study's reduced outputs: a run whose figure needs them runs again).
fn done(dir: &Path, spec: &RunSpec, cfg: &CaseConfig) -> bool {
    completed(dir, cfg)
        && (!spec.particles_csv || dir.join("particles_final.csv").exists())
        && (0..spec.snapshots.len()).all(|k| dir.join(format!("particles_snap{k:03}.csv")).exists())
}

/// True if `dir` holds a finished run (completed or suspect) of `cfg` (any thread count).
pub(crate) fn completed(dir: &Path, cfg: &CaseConfig) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) else {
        return false;
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return false;
    };
    let theirs = without_threads(v["parameters"].clone());
    // a suspect run finished too (its budget did not close: what figs 7-8 and 15 are about)
    (v["status"] == "completed" || v["status"] == "suspect") && parameters(cfg) == Some(theirs)
}

/// Run a study (all figures or one) and draw the figures.
pub fn reproduce(opts: &ReproduceOptions) -> anyhow::Result<Vec<PathBuf>> {
    let plan = Plan::new(opts.study, opts.quick);
    let all = opts.study.figures();
    let figs: Vec<u32> = match opts.figure {
        Some(f) if all.contains(&f) => vec![f],
        Some(f) => bail!(
            "no figure {f} in the {} study (allowed: {:?}; 0 is our own addition)",
            opts.study.name(),
            all
        ),
        None => all,
    };
    let mut wanted: Vec<Run> = Vec::new();
    for f in &figs {
        for r in figure(&plan, *f)?.runs() {
            if !wanted.contains(&r) {
                wanted.push(r);
            }
        }
    }
    let runs_dir = opts.out.join("runs");
    let specs: Vec<(RunSpec, CaseConfig)> = wanted
        .iter()
        .map(|&r| {
            let s = plan.run(r);
            let c = config(&s, opts.threads)?;
            Ok((s, c))
        })
        .collect::<anyhow::Result<_>>()?;
    let cost = |c: &CaseConfig| estimated_particles(c) * estimated_steps(c);
    // cheapest first: an interrupted study has finished (and can commit) the most runs
    let mut todo: Vec<&(RunSpec, CaseConfig)> = specs
        .iter()
        .filter(|(s, c)| !done(&runs_dir.join(&s.name), s, c))
        .collect();
    todo.sort_by(|a, b| cost(&a.1).total_cmp(&cost(&b.1)));
    if opts.dry_run {
        println!("run,state,particles,steps,particle_steps");
        for (s, c) in &specs {
            let dir = runs_dir.join(&s.name);
            let state = if done(&dir, s, c) {
                "done"
            } else if resumable(&dir, c) {
                "interrupted"
            } else {
                "to do"
            };
            println!(
                "{},{state},{:.0},{:.0},{:.3e}",
                s.name,
                estimated_particles(c),
                estimated_steps(c),
                cost(c)
            );
        }
        return Ok(Vec::new());
    }
    std::fs::create_dir_all(&runs_dir)
        .with_context(|| format!("cannot create {}", runs_dir.display()))?;
    let total_cost: f64 = todo.iter().map(|(_, c)| cost(c)).sum();
    // a conservative first guess of the speed, replaced by the measured one
    let mut rate = 4.0e5;
    eprintln!(
        "reproduce {}{}: {} runs ({} already done), ~{:.2e} particle-steps, first estimate {:.0} min",
        opts.study.name(),
        if opts.quick { " --quick" } else { "" },
        specs.len(),
        specs.len() - todo.len(),
        total_cost,
        total_cost / rate / 60.0
    );
    let start = Instant::now();
    let mut done_cost = 0.0;
    for (k, (spec, cfg)) in todo.iter().enumerate() {
        let dir = runs_dir.join(&spec.name);
        eprintln!(
            "[{}/{}] {}: {} {}, ~{:.0} steps; remaining ~{:.1} min",
            k + 1,
            todo.len(),
            spec.name,
            spec.case,
            spec.sets.join(" "),
            estimated_steps(cfg),
            (total_cost - done_cost) / rate / 60.0
        );
        let ro = RunOptions {
            out: dir.clone(),
            quiet: true,
            particles_csv: spec.particles_csv,
            snapshot_times: spec.snapshots.clone(),
        };
        let s: Summary = if resumable(&dir, cfg) {
            eprintln!(
                "      resuming from {}",
                dir.join("checkpoint.bin").display()
            );
            let threads = [(
                "threads".to_string(),
                toml::Value::Integer(opts.threads as i64),
            )];
            resume_into(&ro, &threads)
        } else {
            run_case(cfg, &ro)
        }
        .with_context(|| {
            format!(
                "run {} (the same `deltasph reproduce` command continues the study from its \
                 last checkpoint)",
                spec.name
            )
        })?;
        done_cost += cost(cfg);
        rate = done_cost / start.elapsed().as_secs_f64().max(1e-3);
        eprintln!(
            "      done in {:.1} s: E_tot drift {:.2e}, Q_δ {:.3e}, E_C−E_C0 {:.2e} (× E_m0)",
            s.wall_s, s.e_tot_drift_over_e_m0, s.q_delta_over_e_m0, s.e_c_change_over_e_m0
        );
    }
    let mut written = Vec::new();
    let mut report = String::new();
    writeln!(
        report,
        "# {} study{}: measured values\n\n| figure | curve | final | min | max |\n|---|---|---|---|---|",
        opts.study.name(),
        if opts.quick { " (--quick)" } else { "" }
    )?;
    for f in figs {
        written.extend(draw(f, &plan, &runs_dir, &opts.out, &mut report)?);
    }
    let rep = opts.out.join("reproduction_summary.md");
    std::fs::write(&rep, report).with_context(|| format!("cannot write {}", rep.display()))?;
    written.push(rep);
    Ok(written)
}

/// What to plot from a run.
#[derive(Clone, Copy)]
enum Quantity {
    EmRel,
    EcRel,
    QDelta,
    EtotRel,
    A,
    AExact,
    /// E_m/E_m0.
    EmRatio,
    /// The impact's analytic E_m/E_m0 (probes.csv).
    EmExact,
    /// The 3D drop's stretched semi-axis c (z) and its ODE value.
    C,
    CExact,
}

impl Quantity {
    fn column(self) -> (&'static str, bool) {
        match self {
            Quantity::EmRel => ("E_m", false),
            Quantity::EcRel => ("E_c", false),
            Quantity::QDelta => ("Q_delta", false),
            Quantity::EtotRel => ("E_tot", false),
            Quantity::A => ("a", true),
            Quantity::AExact => ("a_exact", true),
            Quantity::EmRatio => ("E_m", false),
            Quantity::EmExact => ("E_m_exact", true),
            Quantity::C => ("c", true),
            Quantity::CExact => ("c_exact", true),
        }
    }
}

/// (t / time unit, value) of a quantity of a run.
fn series(dir: &Path, q: Quantity) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("summary.json"))
            .with_context(|| format!("cannot read {}", dir.join("summary.json").display()))?,
    )?;
    // `period`: run directories written before `time_unit` existed
    let period = summary["time_unit"]
        .as_f64()
        .or(summary["period"].as_f64())
        .context("summary.json without time_unit")?;
    let (col, probe) = q.column();
    let energy = Table::read(&dir.join("energy.csv"))?;
    let e_m = energy.col("E_m")?;
    let e_m0 = e_m[0];
    let table = if probe {
        Table::read(&dir.join("probes.csv"))?
    } else {
        energy
    };
    let t: Vec<f64> = table.col("t")?.iter().map(|t| t / period).collect();
    let v = table.col(col)?;
    let v0 = v[0];
    let y = match q {
        Quantity::EmRel => v.iter().map(|x| x / e_m0 - 1.0).collect(),
        Quantity::EcRel | Quantity::EtotRel => v.iter().map(|x| (x - v0) / e_m0).collect(),
        Quantity::QDelta => v.iter().map(|x| x / e_m0).collect(),
        Quantity::A | Quantity::AExact | Quantity::C | Quantity::CExact => v,
        Quantity::EmRatio | Quantity::EmExact => v.iter().map(|x| x / e_m0).collect(),
    };
    Ok((t, y))
}

struct Curve {
    label: String,
    run: Run,
    q: Quantity,
    dashed: bool,
}

fn curve(label: &str, run: Run, q: Quantity) -> Curve {
    Curve {
        label: label.into(),
        run,
        q,
        dashed: false,
    }
}

/// How a figure is drawn, with the runs it reads.
enum Figure {
    /// A line chart of quantities of runs against time: its file (PNG and CSV), title, y label.
    Lines {
        file: &'static str,
        title: String,
        ylabel: &'static str,
        curves: Vec<Curve>,
    },
    /// Fig. 1: the particles of a run at its start and its end.
    Particles(Run),
    /// Fig. 11: pressure snapshots, δ-SPH in the upper half and standard SPH in the lower.
    Pressure { delta: Run, standard: Run },
    /// Our aspect-ratio study: E_m/E_m0 at the end of runs of several L/H.
    Aspect([(Run, f64); 3]),
}

impl Figure {
    /// The runs the figure reads, each once, in the order it names them.
    fn runs(&self) -> Vec<Run> {
        let all: Vec<Run> = match self {
            Figure::Lines { curves, .. } => curves.iter().map(|c| c.run).collect(),
            Figure::Particles(r) => vec![*r],
            Figure::Pressure { delta, standard } => vec![*delta, *standard],
            Figure::Aspect(points) => points.iter().map(|(r, _)| *r).collect(),
        };
        let mut runs = Vec::new();
        for r in all {
            if !runs.contains(&r) {
                runs.push(r);
            }
        }
        runs
    }
}

/// The figures of the studies: what each one draws from which runs (the table the study runs
/// and draws from).
fn figure(plan: &Plan, fig: u32) -> anyhow::Result<Figure> {
    use Quantity::*;
    use Res::*;
    let [lo, mid, hi] = plan.res;
    let rl = |r: u32| match plan.study.plane() {
        Study::Impact => format!("L/Δx = {r}"),
        _ => format!("R/Δx = {r}"),
    };
    let q = match (plan.study.is_3d(), plan.quick) {
        (false, false) => "",
        (false, true) => " (quick)",
        (true, false) => " (3D)",
        (true, true) => " (3D, quick)",
    };
    let exact = |run: Run| Curve {
        dashed: true,
        ..curve("incompressible (pressure impulse)", run, EmExact)
    };
    if plan.study.is_3d() && !plan.study.figures().contains(&fig) {
        bail!("no figure {fig} in the {} study", plan.study.name());
    }
    let lines = |file, title, ylabel, curves| Figure::Lines {
        file,
        title,
        ylabel,
        curves,
    };
    Ok(match (plan.study, fig) {
        (Study::Drop3d, 2) => lines(
            "fig02_semi_axes_3d",
            format!("Fig. 2 in 3D: semi-axes a(t) (x) and c(t) (z), δ-SPH, R/Δx = {hi}{q}"),
            "semi-axis / R",
            vec![
                curve("a, δ-SPH", Run::Delta(Hi), A),
                Curve {
                    dashed: true,
                    ..curve("a, analytic", Run::Delta(Hi), AExact)
                },
                curve("c, δ-SPH", Run::Delta(Hi), C),
                Curve {
                    dashed: true,
                    ..curve("c, analytic", Run::Delta(Hi), CExact)
                },
            ],
        ),
        (Study::Drop, 1) => Figure::Particles(Run::Delta(Mid)),
        (Study::Impact, 11) => Figure::Pressure {
            delta: Run::IDelta(Mid),
            standard: Run::IStd(Mid),
        },
        (Study::Impact, 0) => Figure::Aspect([
            (Run::IAspect(Aspect::Half), 0.5),
            (Run::IDelta(Mid), 1.0),
            (Run::IAspect(Aspect::Two), 2.0),
        ]),
        (Study::Impact3d, f) => match f {
            12 => lines(
                "fig12_impact3d_e_m_delta",
                format!("Fig. 12 in 3D: mechanical energy, δ-SPH, cubes{q}"),
                "E_M / E_M0",
                vec![
                    curve(&rl(lo), Run::IDelta(Lo), EmRatio),
                    curve(&rl(mid), Run::IDelta(Mid), EmRatio),
                    curve(&rl(hi), Run::IDelta(Hi), EmRatio),
                    exact(Run::IDelta(Hi)),
                ],
            ),
            _ => lines(
                "fig13_impact3d_q_delta",
                format!("Fig. 13 in 3D: Q_δ, δ-SPH, cubes{q}"),
                "Q_δ / E_M0",
                vec![
                    curve(&rl(lo), Run::IDelta(Lo), QDelta),
                    curve(&rl(mid), Run::IDelta(Mid), QDelta),
                    curve(&rl(hi), Run::IDelta(Hi), QDelta),
                ],
            ),
        },
        (Study::Impact, 12) => lines(
            "fig12_impact_e_m_delta",
            format!("Fig. 12: mechanical energy, δ-SPH{q}"),
            "E_M / E_M0",
            vec![
                curve(&rl(lo), Run::IDelta(Lo), EmRatio),
                curve(&rl(mid), Run::IDelta(Mid), EmRatio),
                curve(&rl(hi), Run::IDelta(Hi), EmRatio),
                exact(Run::IDelta(Hi)),
            ],
        ),
        (Study::Impact, 13) => lines(
            "fig13_impact_q_delta",
            format!("Fig. 13: Q_δ, δ-SPH{q}"),
            "Q_δ / E_M0",
            vec![
                curve(&rl(lo), Run::IDelta(Lo), QDelta),
                curve(&rl(mid), Run::IDelta(Mid), QDelta),
                curve(&rl(hi), Run::IDelta(Hi), QDelta),
            ],
        ),
        (Study::Impact, 14) => lines(
            "fig14_impact_energy",
            format!("Fig. 14: energy components, δ-SPH, L/Δx = {hi}{q}"),
            "energy / E_M0",
            vec![
                curve("E_M/E_M0 − 1", Run::IDelta(Hi), EmRel),
                curve("(E_C − E_C0)/E_M0", Run::IDelta(Hi), EcRel),
                curve("Q_δ/E_M0", Run::IDelta(Hi), QDelta),
                curve("(E_tot − E_tot0)/E_M0", Run::IDelta(Hi), EtotRel),
            ],
        ),
        (Study::Impact, 15) => lines(
            "fig15_impact_e_m_standard",
            format!("Fig. 15: mechanical energy, standard SPH{q}"),
            "E_M / E_M0",
            vec![
                curve(&rl(lo), Run::IStd(Lo), EmRatio),
                curve(&rl(mid), Run::IStd(Mid), EmRatio),
                curve(&rl(hi), Run::IStd(Hi), EmRatio),
                exact(Run::IStd(Hi)),
            ],
        ),
        (Study::Impact, 16) => lines(
            "fig16_impact_e_m_alpha",
            format!("Fig. 16: mechanical energy, α-SPH (α = 0.01){q}"),
            "E_M / E_M0",
            vec![
                curve(&rl(lo), Run::IAlpha(Lo), EmRatio),
                curve(&rl(mid), Run::IAlpha(Mid), EmRatio),
                curve(&rl(hi), Run::IAlpha(Hi), EmRatio),
                exact(Run::IAlpha(Hi)),
            ],
        ),
        (Study::Impact, _) => bail!("no figure {fig} in the impact study"),
        (_, 2) => lines(
            "fig02_semi_axis",
            format!("Fig. 2: semi-axis a(t), δ-SPH, R/Δx = {hi}{q}"),
            "a / R",
            vec![
                curve("δ-SPH", Run::Delta(Hi), A),
                Curve {
                    dashed: true,
                    ..curve("analytic", Run::Delta(Hi), AExact)
                },
            ],
        ),
        (_, 3) => lines(
            "fig03_energy",
            format!("Fig. 3: energy components, δ-SPH, R/Δx = {hi}{q}"),
            "energy / E_M0",
            vec![
                curve("E_M/E_M0 − 1", Run::Delta(Hi), EmRel),
                curve("(E_C − E_C0)/E_M0", Run::Delta(Hi), EcRel),
                curve("Q_δ/E_M0", Run::Delta(Hi), QDelta),
                curve("(E_tot − E_tot0)/E_M0", Run::Delta(Hi), EtotRel),
            ],
        ),
        (_, 4) => lines(
            "fig04_q_delta_elongation",
            format!("Fig. 4: Q_δ for several A0/B, δ-SPH, R/Δx = {hi}{q}"),
            "Q_δ / E_M0",
            vec![
                curve("A0/B = 0.5", Run::Elong(Elongation::Half), QDelta),
                curve("A0/B = 1", Run::Delta(Hi), QDelta),
                curve("A0/B = 1.5", Run::Elong(Elongation::ThreeHalves), QDelta),
                curve("A0/B = 2", Run::Elong(Elongation::Two), QDelta),
            ],
        ),
        (_, 5) => lines(
            "fig05_e_m_resolution",
            format!("Fig. 5: mechanical energy, δ-SPH{q}"),
            "E_M/E_M0 − 1",
            vec![
                curve(&rl(lo), Run::Delta(Lo), EmRel),
                curve(&rl(mid), Run::Delta(Mid), EmRel),
                curve(&rl(hi), Run::Delta(Hi), EmRel),
            ],
        ),
        (_, 6) => lines(
            "fig06_e_c_resolution",
            format!("Fig. 6: compressible energy, δ-SPH{q}"),
            "(E_C − E_C0)/E_M0",
            vec![
                curve(&rl(lo), Run::Delta(Lo), EcRel),
                curve(&rl(mid), Run::Delta(Mid), EcRel),
                curve(&rl(hi), Run::Delta(Hi), EcRel),
            ],
        ),
        (_, 7) => lines(
            "fig07_standard_e_m",
            format!("Fig. 7: mechanical energy, standard SPH, CFL = 2, R/Δx = {hi}{q}"),
            "E_M/E_M0 − 1",
            vec![curve("standard SPH", Run::Std2(Hi), EmRel)],
        ),
        (_, 8) => lines(
            "fig08_standard_e_tot",
            format!("Fig. 8: total energy, standard SPH, CFL = 2{q}"),
            "(E_tot − E_tot0)/E_M0",
            vec![
                curve(&rl(lo), Run::Std2(Lo), EtotRel),
                curve(&rl(mid), Run::Std2(Mid), EtotRel),
                curve(&rl(hi), Run::Std2(Hi), EtotRel),
            ],
        ),
        (_, 9) => lines(
            "fig09_standard_cfl01",
            format!("Fig. 9: standard SPH, CFL = 0.1, R/Δx = {mid}{q}"),
            "energy / E_M0",
            vec![
                curve("E_M/E_M0 − 1", Run::Std01(Mid), EmRel),
                curve("(E_C − E_C0)/E_M0", Run::Std01(Mid), EcRel),
                curve("(E_tot − E_tot0)/E_M0", Run::Std01(Mid), EtotRel),
            ],
        ),
        (_, 10) => lines(
            "fig10_standard_cfl01_e_c",
            format!("Fig. 10: compressible energy, standard SPH, CFL = 0.1{q}"),
            "(E_C − E_C0)/E_M0",
            vec![
                curve(&rl(lo), Run::Std01(Lo), EcRel),
                curve(&rl(mid), Run::Std01(Mid), EcRel),
                curve(&rl(hi), Run::Std01(Hi), EcRel),
            ],
        ),
        (_, 0) => lines(
            "fig00_drop_rk4_vs_symplectic",
            format!("Standard SPH, CFL = 0.1, R/Δx = {lo}: RK4 vs symplectic{q}"),
            "energy / E_M0",
            vec![
                curve("(E_C − E_C0)/E_M0, RK4", Run::Std01(Lo), EcRel),
                Curve {
                    dashed: true,
                    ..curve("(E_C − E_C0)/E_M0, symplectic", Run::Sym01(Lo), EcRel)
                },
                curve("E_M/E_M0 − 1, RK4", Run::Std01(Lo), EmRel),
                Curve {
                    dashed: true,
                    ..curve("E_M/E_M0 − 1, symplectic", Run::Sym01(Lo), EmRel)
                },
                curve("(E_tot − E_tot0)/E_M0, RK4", Run::Std01(Lo), EtotRel),
            ],
        ),
        _ => bail!("no figure {fig} in the drop study"),
    })
}

/// Draw one figure: PNG + long-format CSV (series, t_over_T, value) + rows of the report.
fn draw(
    fig: u32,
    plan: &Plan,
    runs: &Path,
    out: &Path,
    report: &mut String,
) -> anyhow::Result<Vec<PathBuf>> {
    let (file, title, ylabel, curves) = match figure(plan, fig)? {
        Figure::Lines {
            file,
            title,
            ylabel,
            curves,
        } => (file, title, ylabel, curves),
        Figure::Particles(run) => return draw_particles(plan, run, runs, out, report),
        Figure::Pressure { delta, standard } => {
            return draw_pressure(plan, [delta, standard], runs, out, report);
        }
        Figure::Aspect(points) => return draw_aspect(plan, &points, runs, out, report),
    };
    // fig. 4 compares runs of different durations: show them over the common range
    let t_cut = if fig == 4 {
        curves
            .iter()
            .map(|c| series(&runs.join(c.run.name()), c.q).map(|(t, _)| *t.last().unwrap_or(&0.0)))
            .collect::<anyhow::Result<Vec<f64>>>()?
            .into_iter()
            .fold(f64::INFINITY, f64::min)
    } else {
        f64::INFINITY
    };
    let mut series_list = Vec::new();
    let mut csv = String::from("series,t_over_unit,value\n");
    for (k, c) in curves.iter().enumerate() {
        let (t, y) = series(&runs.join(c.run.name()), c.q)?;
        let keep = t.iter().take_while(|x| **x <= t_cut * (1.0 + 1e-9)).count();
        let (t, y) = (t[..keep].to_vec(), y[..keep].to_vec());
        for (a, b) in t.iter().zip(&y) {
            writeln!(csv, "\"{}\",{a:e},{b:e}", c.label)?;
        }
        let (mn, mx) = y
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
        writeln!(
            report,
            "| {file} | {} | {:.4e} | {mn:.4e} | {mx:.4e} |",
            c.label,
            y.last().copied().unwrap_or(f64::NAN)
        )?;
        let color = if c.label == "analytic" || c.label.starts_with("incompressible") {
            plotters::style::BLACK
        } else {
            COLORS[k % COLORS.len()]
        };
        let mut s = Series::new(&c.label, t, y, color);
        s.dashed = c.dashed;
        series_list.push(s);
    }
    let png = out.join(format!("{file}.png"));
    let xlabel = match plan.study.plane() {
        Study::Drop => "t / T",
        _ => "t U / L",
    };
    line_chart(&png, &title, xlabel, ylabel, &series_list)?;
    let csv_path = out.join(format!("{file}.csv"));
    std::fs::write(&csv_path, csv)
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    Ok(vec![png, csv_path])
}

/// Fig. 1: particles at the initial and final instant with the analytic free surface.
fn draw_particles(
    plan: &Plan,
    run: Run,
    runs: &Path,
    out: &Path,
    report: &mut String,
) -> anyhow::Result<Vec<PathBuf>> {
    let dir = runs.join(run.name());
    let load = |f: &str| -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
        let t = Table::read(&dir.join(f))?;
        Ok((t.col("x")?, t.col("y")?))
    };
    let (x0, y0) = load("particles_initial.csv")?;
    let (x1, y1) = load("particles_final.csv")?;
    let probes = Table::read(&dir.join("probes.csv"))?;
    let (ae, be, a) = (
        probes.col("a_exact")?,
        probes.col("b_exact")?,
        probes.col("a")?,
    );
    let (t_end, a_end, b_end) = (
        *probes.col("t")?.last().unwrap(),
        *ae.last().unwrap(),
        *be.last().unwrap(),
    );
    let png = out.join("fig01_particles.png");
    particle_panels(
        &png,
        &format!(
            "Fig. 1: δ-SPH drop, R/Δx = {}{}",
            plan.res[1],
            if plan.quick { " (quick)" } else { "" }
        ),
        &[
            ParticlePanel {
                title: format!("final instant t = {t_end:.3}"),
                x: x1.clone(),
                y: y1.clone(),
                ellipse: (a_end, b_end),
            },
            ParticlePanel {
                title: "initial instant t = 0".into(),
                x: x0.clone(),
                y: y0.clone(),
                ellipse: (1.0, 1.0),
            },
        ],
    )?;
    let mut csv = String::from("instant,x,y\n");
    for (x, y) in x0.iter().zip(&y0) {
        writeln!(csv, "initial,{x:e},{y:e}")?;
    }
    for (x, y) in x1.iter().zip(&y1) {
        writeln!(csv, "final,{x:e},{y:e}")?;
    }
    // the analytic free surface at the final instant: semi-axes in the x, y columns
    writeln!(csv, "analytic_semi_axes_final,{a_end:e},{b_end:e}")?;
    let csv_path = out.join("fig01_particles.csv");
    std::fs::write(&csv_path, csv)
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    writeln!(
        report,
        "| fig01_particles | a (second moment) vs analytic at t = {t_end:.3} | {:.4e} | analytic {a_end:.4e} | |",
        a.last().unwrap()
    )?;
    Ok(vec![png, csv_path])
}

fn summary_json(dir: &Path) -> anyhow::Result<serde_json::Value> {
    let p = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    Ok(serde_json::from_str(&text)?)
}

/// Fig. 11: pressure snapshots, δ-SPH in the upper half and standard SPH in the lower half.
fn draw_pressure(
    plan: &Plan,
    [delta, standard]: [Run; 2],
    runs: &Path,
    out: &Path,
    report: &mut String,
) -> anyhow::Result<Vec<PathBuf>> {
    let (dd, ds) = (runs.join(delta.name()), runs.join(standard.name()));
    let par = &summary_json(&dd)?["parameters"];
    let (rho0, u, mach, l) = (
        par["rho0"].as_f64().unwrap_or(1.0),
        par["U"].as_f64().unwrap_or(1.0),
        par["mach"].as_f64().unwrap_or(0.01),
        par["L"].as_f64().unwrap_or(1.0),
    );
    let p_ref = rho0 * u * u / mach; // ρ0 c0 U, the water-hammer pressure
    let times = Table::read(&dd.join("snapshots.csv"))?.col("t")?;
    let mut panels = Vec::new();
    let mut csv = String::from("snapshot,t_U_over_L,scheme,x,y,p_over_rho0_c0_U\n");
    for (k, t) in times.iter().enumerate() {
        let mut panel = FieldPanel {
            title: format!("t U/L = {:.3}", t * u / l),
            x: vec![],
            y: vec![],
            value: vec![],
        };
        for (dir, upper, name) in [(&dd, true, "delta"), (&ds, false, "standard")] {
            let tab = Table::read(&dir.join(format!("particles_snap{k:03}.csv")))?;
            let (x, y, p) = (tab.col("x")?, tab.col("y")?, tab.col("p")?);
            for i in 0..x.len() {
                if (y[i] >= 0.0) == upper {
                    panel.x.push(x[i] / l);
                    panel.y.push(y[i] / l);
                    panel.value.push(p[i] / p_ref);
                    writeln!(
                        csv,
                        "{k},{:e},{name},{:e},{:e},{:e}",
                        t * u / l,
                        x[i],
                        y[i],
                        p[i] / p_ref
                    )?;
                }
            }
        }
        panels.push(panel);
    }
    // colour range: the 99th percentile of |p| over all snapshots
    let mut all: Vec<f64> = panels
        .iter()
        .flat_map(|p| p.value.iter().map(|v| v.abs()))
        .collect();
    all.sort_by(f64::total_cmp);
    let vmax = all
        .get((all.len() as f64 * 0.99) as usize)
        .copied()
        .unwrap_or(1.0)
        .max(1e-6);
    let png = out.join("fig11_impact_pressure.png");
    field_panels(
        &png,
        &format!(
            "Fig. 11: pressure, δ-SPH (upper half) and standard SPH (lower half), L/Δx = {}{}",
            plan.res[1],
            if plan.quick { " (quick)" } else { "" }
        ),
        &panels,
        2,
        vmax,
        "p / (ρ0 c0 U)",
    )?;
    let csv_path = out.join("fig11_impact_pressure.csv");
    std::fs::write(&csv_path, csv)
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    writeln!(
        report,
        "| fig11_impact_pressure | colour range ± p/(ρ0c0U) | {vmax:.3} | | |"
    )?;
    Ok(vec![png, csv_path])
}

/// Our aspect-ratio study: final E_m/E_m0 of δ-SPH vs the analytic plateau for L/H ∈ {0.5, 1, 2}.
fn draw_aspect(
    plan: &Plan,
    points: &[(Run, f64)],
    runs: &Path,
    out: &Path,
    report: &mut String,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut lh = Vec::new();
    let mut measured = Vec::new();
    let mut csv = String::from("L_over_H,E_m_final_over_E_m0,analytic_plateau\n");
    for &(run, ratio) in points {
        let s = summary_json(&runs.join(run.name()))?;
        let e = s["e_m_final_over_e_m0"]
            .as_f64()
            .context("summary without e_m_final_over_e_m0")?;
        let plateau = 1.0 - energy_loss_ratio(ratio);
        writeln!(csv, "{ratio},{e:e},{plateau:e}")?;
        writeln!(
            report,
            "| fig00_impact_aspect_ratio | L/H = {ratio}: E_m/E_m0 at tU/L = 3 (analytic {plateau:.4}) | {e:.4e} | | |"
        )?;
        lh.push(ratio);
        measured.push(e);
    }
    let xs: Vec<f64> = (0..=200).map(|k| 0.25 + 3.75 * k as f64 / 200.0).collect();
    let ys: Vec<f64> = xs.iter().map(|&r| 1.0 - energy_loss_ratio(r)).collect();
    let mut pts = Series::new(
        &format!("δ-SPH, L/Δx = {}, tU/L = 3", plan.res[1]),
        lh,
        measured,
        COLORS[1],
    );
    pts.markers = true;
    let png = out.join("fig00_impact_aspect_ratio.png");
    line_chart(
        &png,
        &format!(
            "Impact: energy after impact vs aspect ratio{}",
            if plan.quick { " (quick)" } else { "" }
        ),
        "L / H",
        "E_M / E_M0 after the impact",
        &[
            Series::new("incompressible 1 − ΔE/E0", xs, ys, plotters::style::BLACK).dashed(),
            pts,
        ],
    )?;
    let csv_path = out.join("fig00_impact_aspect_ratio.csv");
    std::fs::write(&csv_path, csv)
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    Ok(vec![png, csv_path])
}
