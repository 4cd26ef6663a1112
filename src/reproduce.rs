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

use crate::cases::patch_impact::energy_loss_ratio;
use crate::io::config::{CaseConfig, load, parse_overrides};
use crate::plot::{
    COLORS, FieldPanel, ParticlePanel, Series, Table, field_panels, line_chart, particle_panels,
};
use crate::run::{
    RunOptions, Summary, drop_physics, drop_times, impact_physics, resume_into, run_case,
};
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

    fn run(&self, name: &str) -> RunSpec {
        let r = |k: usize| format!("resolution={}", self.res[k]);
        let idx = |s: &str| match s {
            "lo" => 0,
            "mid" => 1,
            _ => 2,
        };
        let parts: Vec<&str> = name.split('_').collect();
        let mut sets: Vec<String> = Vec::new();
        let mut particles_csv = false;
        let mut snapshots = Vec::new();
        let mut case = "oscillating_drop";
        match parts[0] {
            // δ-SPH, A0/B = 1, the resolution study (12 periods)
            "delta" => {
                sets.extend([
                    r(idx(parts[1])),
                    "scheme=delta".into(),
                    self.periods(12.0, 4.0),
                ]);
                particles_csv = parts[1] == "mid";
            }
            // δ-SPH at the finest resolution, A0/B ∈ {0.5, 1.5, 2} (3 periods)
            "elong" => {
                sets.extend([
                    r(2),
                    "scheme=delta".into(),
                    format!("A0={}", parts[1]),
                    self.periods(3.0, 1.0),
                ]);
            }
            // standard SPH at CFL = 2 (6 periods)
            "std2" => {
                sets.extend([r(idx(parts[1])), "scheme=standard".into(), "cfl=2".into()]);
                sets.push(self.periods(6.0, 2.0));
            }
            // standard SPH at CFL = 0.1, RK4 or symplectic (1 period)
            "std01" | "sym01" => {
                sets.extend([r(idx(parts[1])), "scheme=standard".into(), "cfl=0.1".into()]);
                sets.push(self.periods(1.0, 0.5));
                if parts[0] == "sym01" {
                    sets.push("integrator=symplectic".into());
                }
            }
            // the impact: δ-SPH, standard SPH, α-SPH (α = 0.01) to tU/L = 3, L/H = 1, Ma = 0.01
            "idelta" | "istd" | "ialpha" => {
                case = "patch_impact";
                let scheme = match parts[0] {
                    "idelta" => "delta",
                    "istd" => "standard",
                    _ => "alpha",
                };
                sets.extend([
                    r(idx(parts[1])),
                    format!("scheme={scheme}"),
                    "t_end=3".into(),
                ]);
                // standard SPH at CFL 0.1, as the paper's drop: at the default 0.5 its
                // particle-scale pressure noise is damped by RK4 itself (E_tot −9% by tU/L = 3 at
                // L/Δx = 25, −8.5% at 100), which hides the E_m → E_C transfer of Fig. 15; at
                // 0.1 E_tot closes to 5e-5 and the lost E_m is found in E_C, as the paper says
                if scheme == "standard" {
                    sets.push("cfl=0.1".into());
                }
                if parts[1] == "mid" && scheme != "alpha" {
                    snapshots = IMPACT_SNAPSHOTS.to_vec();
                }
            }
            // our aspect-ratio study: δ-SPH at the middle resolution, L/H ∈ {0.5, 2}
            "iaspect" => {
                case = "patch_impact";
                let lh: f64 = parts[1].parse().expect("aspect ratio");
                sets.extend([r(1), "scheme=delta".into(), "t_end=3".into()]);
                sets.push(format!("H={}", 1.0 / lh));
            }
            _ => unreachable!("unknown run {name}"),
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
            name: name.into(),
            case,
            sets,
            particles_csv,
            snapshots,
        }
    }
}

/// The runs each figure needs.
fn runs_for(study: Study, fig: u32) -> &'static [&'static str] {
    if study.is_3d() && !study.figures().contains(&fig) {
        return &[];
    }
    match (study.plane(), fig) {
        (Study::Drop, 0) => &["std01_lo", "sym01_lo"],
        (Study::Drop, 1) => &["delta_mid"],
        (Study::Drop, 2 | 3) => &["delta_hi"],
        (Study::Drop, 4) => &["elong_0.5", "delta_hi", "elong_1.5", "elong_2"],
        (Study::Drop, 5 | 6) => &["delta_lo", "delta_mid", "delta_hi"],
        (Study::Drop, 7) => &["std2_hi"],
        (Study::Drop, 8) => &["std2_lo", "std2_mid", "std2_hi"],
        (Study::Drop, 9) => &["std01_mid"],
        (Study::Drop, 10) => &["std01_lo", "std01_mid", "std01_hi"],
        (Study::Impact, 0) => &["iaspect_0.5", "idelta_mid", "iaspect_2"],
        (Study::Impact, 11) => &["idelta_mid", "istd_mid"],
        (Study::Impact, 12 | 13) => &["idelta_lo", "idelta_mid", "idelta_hi"],
        (Study::Impact, 14) => &["idelta_hi"],
        (Study::Impact, 15) => &["istd_lo", "istd_mid", "istd_hi"],
        (Study::Impact, 16) => &["ialpha_lo", "ialpha_mid", "ialpha_hi"],
        _ => &[],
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
    match cfg {
        CaseConfig::Drop(c) => {
            let phys = drop_physics(c);
            let (_, t_end) = drop_times(c);
            t_end / (c.cfl.unwrap_or(2.0) * phys.h() / (phys.c0 + 1.5 * c.a0 * c.r))
        }
        CaseConfig::Impact(c) => {
            let phys = impact_physics(c);
            c.t_end.unwrap_or(3.0) / (c.cfl.unwrap_or(0.5) * phys.h() / (phys.c0 + c.u))
        }
        CaseConfig::Drop3d(c) => {
            let phys = crate::run::drop3d_physics(c);
            let (_, t_end) = crate::run::drop3d_times(c);
            t_end / (c.cfl.unwrap_or(2.0) * phys.h() / (phys.c0 + 1.5 * c.a0 * c.r))
        }
        CaseConfig::Impact3d(c) => {
            let h = c.h_over_dx * c.l / c.resolution as f64;
            c.t_end.unwrap_or(3.0) / (c.cfl.unwrap_or(0.5) * h / (c.c0() + c.u))
        }
        CaseConfig::UserTank(c) => {
            let h = c.h_over_dx * c.dx;
            let speed = c.c0.unwrap_or(1.0) + (2.0 * c.g() * c.depth()).sqrt();
            c.t_end / (c.cfl.unwrap_or(2.0) * h / speed)
        }
        other => crate::with_gravity_case!(other, |c| c.estimated_steps(), unreachable!()),
    }
}

/// Particles of a run, estimated from its configuration (before allocating anything).
pub(crate) fn estimated_particles(cfg: &CaseConfig) -> f64 {
    match cfg {
        CaseConfig::Drop(c) => std::f64::consts::PI * (c.resolution as f64).powi(2),
        CaseConfig::Impact(c) => 2.0 * (c.resolution as f64).powi(2) * c.h / c.l,
        CaseConfig::Drop3d(c) => 4.0 / 3.0 * std::f64::consts::PI * (c.resolution as f64).powi(3),
        CaseConfig::Impact3d(c) => {
            let w = c.w.unwrap_or(1.0);
            2.0 * (c.resolution as f64).powi(3) * c.h / c.l * w / c.l
        }
        CaseConfig::UserTank(c) => c.estimated_particles(),
        other => crate::with_gravity_case!(other, |c| c.estimated_particles(), unreachable!()),
    }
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
    let mut names: Vec<&str> = Vec::new();
    for f in &figs {
        for n in runs_for(opts.study, *f) {
            if !names.contains(n) {
                names.push(n);
            }
        }
    }
    let runs_dir = opts.out.join("runs");
    let specs: Vec<(RunSpec, CaseConfig)> = names
        .iter()
        .map(|n| {
            let s = plan.run(n);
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
    run: &'static str,
    q: Quantity,
    dashed: bool,
}

fn curve(label: &str, run: &'static str, q: Quantity) -> Curve {
    Curve {
        label: label.into(),
        run,
        q,
        dashed: false,
    }
}

/// Draw one figure: PNG + long-format CSV (series, t_over_T, value) + rows of the report.
fn draw(
    fig: u32,
    plan: &Plan,
    runs: &Path,
    out: &Path,
    report: &mut String,
) -> anyhow::Result<Vec<PathBuf>> {
    use Quantity::*;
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
    let exact = |run: &'static str| Curve {
        dashed: true,
        ..curve("incompressible (pressure impulse)", run, EmExact)
    };
    if plan.study.is_3d() && !plan.study.figures().contains(&fig) {
        bail!("no figure {fig} in the {} study", plan.study.name());
    }
    let (file, title, ylabel, curves): (&str, String, &str, Vec<Curve>) = match (plan.study, fig) {
        (Study::Drop3d, 2) => (
            "fig02_semi_axes_3d",
            format!("Fig. 2 in 3D: semi-axes a(t) (x) and c(t) (z), δ-SPH, R/Δx = {hi}{q}"),
            "semi-axis / R",
            vec![
                curve("a, δ-SPH", "delta_hi", A),
                Curve {
                    dashed: true,
                    ..curve("a, analytic", "delta_hi", AExact)
                },
                curve("c, δ-SPH", "delta_hi", C),
                Curve {
                    dashed: true,
                    ..curve("c, analytic", "delta_hi", CExact)
                },
            ],
        ),
        (Study::Drop, 1) => return draw_particles(plan, runs, out, report),
        (Study::Impact, 11) => return draw_pressure(plan, runs, out, report),
        (Study::Impact, 0) => return draw_aspect(plan, runs, out, report),
        (Study::Impact3d, f) => match f {
            12 => (
                "fig12_impact3d_e_m_delta",
                format!("Fig. 12 in 3D: mechanical energy, δ-SPH, cubes{q}"),
                "E_M / E_M0",
                vec![
                    curve(&rl(lo), "idelta_lo", EmRatio),
                    curve(&rl(mid), "idelta_mid", EmRatio),
                    curve(&rl(hi), "idelta_hi", EmRatio),
                    exact("idelta_hi"),
                ],
            ),
            _ => (
                "fig13_impact3d_q_delta",
                format!("Fig. 13 in 3D: Q_δ, δ-SPH, cubes{q}"),
                "Q_δ / E_M0",
                vec![
                    curve(&rl(lo), "idelta_lo", QDelta),
                    curve(&rl(mid), "idelta_mid", QDelta),
                    curve(&rl(hi), "idelta_hi", QDelta),
                ],
            ),
        },
        (Study::Impact, 12) => (
            "fig12_impact_e_m_delta",
            format!("Fig. 12: mechanical energy, δ-SPH{q}"),
            "E_M / E_M0",
            vec![
                curve(&rl(lo), "idelta_lo", EmRatio),
                curve(&rl(mid), "idelta_mid", EmRatio),
                curve(&rl(hi), "idelta_hi", EmRatio),
                exact("idelta_hi"),
            ],
        ),
        (Study::Impact, 13) => (
            "fig13_impact_q_delta",
            format!("Fig. 13: Q_δ, δ-SPH{q}"),
            "Q_δ / E_M0",
            vec![
                curve(&rl(lo), "idelta_lo", QDelta),
                curve(&rl(mid), "idelta_mid", QDelta),
                curve(&rl(hi), "idelta_hi", QDelta),
            ],
        ),
        (Study::Impact, 14) => (
            "fig14_impact_energy",
            format!("Fig. 14: energy components, δ-SPH, L/Δx = {hi}{q}"),
            "energy / E_M0",
            vec![
                curve("E_M/E_M0 − 1", "idelta_hi", EmRel),
                curve("(E_C − E_C0)/E_M0", "idelta_hi", EcRel),
                curve("Q_δ/E_M0", "idelta_hi", QDelta),
                curve("(E_tot − E_tot0)/E_M0", "idelta_hi", EtotRel),
            ],
        ),
        (Study::Impact, 15) => (
            "fig15_impact_e_m_standard",
            format!("Fig. 15: mechanical energy, standard SPH{q}"),
            "E_M / E_M0",
            vec![
                curve(&rl(lo), "istd_lo", EmRatio),
                curve(&rl(mid), "istd_mid", EmRatio),
                curve(&rl(hi), "istd_hi", EmRatio),
                exact("istd_hi"),
            ],
        ),
        (Study::Impact, 16) => (
            "fig16_impact_e_m_alpha",
            format!("Fig. 16: mechanical energy, α-SPH (α = 0.01){q}"),
            "E_M / E_M0",
            vec![
                curve(&rl(lo), "ialpha_lo", EmRatio),
                curve(&rl(mid), "ialpha_mid", EmRatio),
                curve(&rl(hi), "ialpha_hi", EmRatio),
                exact("ialpha_hi"),
            ],
        ),
        (Study::Impact, _) => bail!("no figure {fig} in the impact study"),
        (_, 2) => (
            "fig02_semi_axis",
            format!("Fig. 2: semi-axis a(t), δ-SPH, R/Δx = {hi}{q}"),
            "a / R",
            vec![
                curve("δ-SPH", "delta_hi", A),
                Curve {
                    dashed: true,
                    ..curve("analytic", "delta_hi", AExact)
                },
            ],
        ),
        (_, 3) => (
            "fig03_energy",
            format!("Fig. 3: energy components, δ-SPH, R/Δx = {hi}{q}"),
            "energy / E_M0",
            vec![
                curve("E_M/E_M0 − 1", "delta_hi", EmRel),
                curve("(E_C − E_C0)/E_M0", "delta_hi", EcRel),
                curve("Q_δ/E_M0", "delta_hi", QDelta),
                curve("(E_tot − E_tot0)/E_M0", "delta_hi", EtotRel),
            ],
        ),
        (_, 4) => (
            "fig04_q_delta_elongation",
            format!("Fig. 4: Q_δ for several A0/B, δ-SPH, R/Δx = {hi}{q}"),
            "Q_δ / E_M0",
            vec![
                curve("A0/B = 0.5", "elong_0.5", QDelta),
                curve("A0/B = 1", "delta_hi", QDelta),
                curve("A0/B = 1.5", "elong_1.5", QDelta),
                curve("A0/B = 2", "elong_2", QDelta),
            ],
        ),
        (_, 5) => (
            "fig05_e_m_resolution",
            format!("Fig. 5: mechanical energy, δ-SPH{q}"),
            "E_M/E_M0 − 1",
            vec![
                curve(&rl(lo), "delta_lo", EmRel),
                curve(&rl(mid), "delta_mid", EmRel),
                curve(&rl(hi), "delta_hi", EmRel),
            ],
        ),
        (_, 6) => (
            "fig06_e_c_resolution",
            format!("Fig. 6: compressible energy, δ-SPH{q}"),
            "(E_C − E_C0)/E_M0",
            vec![
                curve(&rl(lo), "delta_lo", EcRel),
                curve(&rl(mid), "delta_mid", EcRel),
                curve(&rl(hi), "delta_hi", EcRel),
            ],
        ),
        (_, 7) => (
            "fig07_standard_e_m",
            format!("Fig. 7: mechanical energy, standard SPH, CFL = 2, R/Δx = {hi}{q}"),
            "E_M/E_M0 − 1",
            vec![curve("standard SPH", "std2_hi", EmRel)],
        ),
        (_, 8) => (
            "fig08_standard_e_tot",
            format!("Fig. 8: total energy, standard SPH, CFL = 2{q}"),
            "(E_tot − E_tot0)/E_M0",
            vec![
                curve(&rl(lo), "std2_lo", EtotRel),
                curve(&rl(mid), "std2_mid", EtotRel),
                curve(&rl(hi), "std2_hi", EtotRel),
            ],
        ),
        (_, 9) => (
            "fig09_standard_cfl01",
            format!("Fig. 9: standard SPH, CFL = 0.1, R/Δx = {mid}{q}"),
            "energy / E_M0",
            vec![
                curve("E_M/E_M0 − 1", "std01_mid", EmRel),
                curve("(E_C − E_C0)/E_M0", "std01_mid", EcRel),
                curve("(E_tot − E_tot0)/E_M0", "std01_mid", EtotRel),
            ],
        ),
        (_, 10) => (
            "fig10_standard_cfl01_e_c",
            format!("Fig. 10: compressible energy, standard SPH, CFL = 0.1{q}"),
            "(E_C − E_C0)/E_M0",
            vec![
                curve(&rl(lo), "std01_lo", EcRel),
                curve(&rl(mid), "std01_mid", EcRel),
                curve(&rl(hi), "std01_hi", EcRel),
            ],
        ),
        (_, 0) => (
            "fig00_drop_rk4_vs_symplectic",
            format!("Standard SPH, CFL = 0.1, R/Δx = {lo}: RK4 vs symplectic{q}"),
            "energy / E_M0",
            vec![
                curve("(E_C − E_C0)/E_M0, RK4", "std01_lo", EcRel),
                Curve {
                    dashed: true,
                    ..curve("(E_C − E_C0)/E_M0, symplectic", "sym01_lo", EcRel)
                },
                curve("E_M/E_M0 − 1, RK4", "std01_lo", EmRel),
                Curve {
                    dashed: true,
                    ..curve("E_M/E_M0 − 1, symplectic", "sym01_lo", EmRel)
                },
                curve("(E_tot − E_tot0)/E_M0, RK4", "std01_lo", EtotRel),
            ],
        ),
        _ => bail!("no figure {fig} in the drop study"),
    };
    // fig. 4 compares runs of different durations: show them over the common range
    let t_cut = if fig == 4 {
        curves
            .iter()
            .map(|c| series(&runs.join(c.run), c.q).map(|(t, _)| *t.last().unwrap_or(&0.0)))
            .collect::<anyhow::Result<Vec<f64>>>()?
            .into_iter()
            .fold(f64::INFINITY, f64::min)
    } else {
        f64::INFINITY
    };
    let mut series_list = Vec::new();
    let mut csv = String::from("series,t_over_unit,value\n");
    for (k, c) in curves.iter().enumerate() {
        let (t, y) = series(&runs.join(c.run), c.q)?;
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
    runs: &Path,
    out: &Path,
    report: &mut String,
) -> anyhow::Result<Vec<PathBuf>> {
    let dir = runs.join("delta_mid");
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
    runs: &Path,
    out: &Path,
    report: &mut String,
) -> anyhow::Result<Vec<PathBuf>> {
    let (dd, ds) = (runs.join("idelta_mid"), runs.join("istd_mid"));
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
    runs: &Path,
    out: &Path,
    report: &mut String,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut lh = Vec::new();
    let mut measured = Vec::new();
    let mut csv = String::from("L_over_H,E_m_final_over_E_m0,analytic_plateau\n");
    for (run, ratio) in [
        ("iaspect_0.5", 0.5),
        ("idelta_mid", 1.0),
        ("iaspect_2", 2.0),
    ] {
        let s = summary_json(&runs.join(run))?;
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
