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

use crate::io::config::{DropConfig, load_case, parse_override};
use crate::plot::{COLORS, ParticlePanel, Series, Table, line_chart, particle_panels};
use crate::run::{RunOptions, Summary, drop_physics, drop_times, run_drop};
use anyhow::{Context, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One run of a study.
#[derive(Clone, Debug)]
struct RunSpec {
    name: String,
    sets: Vec<String>,
    particles_csv: bool,
}

/// The plan of the drop study.
struct Plan {
    quick: bool,
    /// R/Δx of the three resolutions (50, 100, 200 or the quick /4).
    res: [u32; 3],
}

impl Plan {
    fn new(quick: bool) -> Self {
        let res = if quick { [12, 25, 50] } else { [50, 100, 200] };
        Self { quick, res }
    }

    /// The duration in periods, full and `--quick` (a third, but whole half-periods: E_C
    /// oscillates with period T/2, so its growth is read at multiples of T/2).
    fn periods(&self, full: f64, quick: f64) -> String {
        format!("periods={}", if self.quick { quick } else { full })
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
            _ => unreachable!("unknown run {name}"),
        }
        RunSpec {
            name: name.into(),
            sets,
            particles_csv,
        }
    }
}

/// The runs each figure needs.
fn runs_for(fig: u32) -> &'static [&'static str] {
    match fig {
        1 => &["delta_mid"],
        2 | 3 => &["delta_hi"],
        4 => &["elong_0.5", "delta_hi", "elong_1.5", "elong_2"],
        5 | 6 => &["delta_lo", "delta_mid", "delta_hi"],
        7 => &["std2_hi"],
        8 => &["std2_lo", "std2_mid", "std2_hi"],
        9 => &["std01_mid"],
        10 => &["std01_lo", "std01_mid", "std01_hi"],
        11 => &["std01_lo", "sym01_lo"],
        _ => &[],
    }
}

pub const FIGURES: std::ops::RangeInclusive<u32> = 1..=11;

#[derive(Clone, Debug)]
pub struct ReproduceOptions {
    pub out: PathBuf,
    pub quick: bool,
    pub figure: Option<u32>,
    pub threads: usize,
}

/// The configuration of a run (with an energy_every that keeps ~3000 rows).
fn config(spec: &RunSpec, threads: usize) -> anyhow::Result<DropConfig> {
    let mut o: Vec<_> = spec
        .sets
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<_, _>>()?;
    o.push(("threads".into(), toml::Value::Integer(threads as i64)));
    let cfg = load_case("oscillating_drop", &o)?;
    let steps = estimated_steps(&cfg);
    let every = (steps / 3000.0).ceil().max(1.0) as i64;
    o.push(("energy_every".into(), toml::Value::Integer(every)));
    Ok(load_case("oscillating_drop", &o)?)
}

/// Steps of a run, estimated from the CFL bound at the initial velocity scale.
fn estimated_steps(cfg: &DropConfig) -> f64 {
    let phys = drop_physics(cfg);
    let (_, t_end) = drop_times(cfg);
    let umax = cfg.a0 * cfg.r * 1.5;
    let dt = cfg.cfl.unwrap_or(2.0) * phys.h() / (phys.c0 + umax);
    t_end / dt
}

fn estimated_particles(cfg: &DropConfig) -> f64 {
    std::f64::consts::PI * (cfg.resolution as f64).powi(2)
}

fn completed(dir: &Path, cfg: &DropConfig) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) else {
        return false;
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return false;
    };
    let Ok(mine) = serde_json::to_value(cfg) else {
        return false;
    };
    // the thread count does not change the result
    let strip = |mut p: serde_json::Value| {
        if let Some(o) = p.as_object_mut() {
            o.remove("threads");
        }
        p
    };
    v["status"] == "completed" && strip(v["parameters"].clone()) == strip(mine)
}

/// Run the drop study (all figures or one) and draw the figures.
pub fn reproduce_drop(opts: &ReproduceOptions) -> anyhow::Result<Vec<PathBuf>> {
    let plan = Plan::new(opts.quick);
    let figs: Vec<u32> = match opts.figure {
        Some(f) if FIGURES.contains(&f) => vec![f],
        Some(f) => {
            bail!("no figure {f} in the drop study (allowed: 1 to 11; 11 is RK4 vs symplectic)")
        }
        None => FIGURES.collect(),
    };
    let mut names: Vec<&str> = Vec::new();
    for f in &figs {
        for n in runs_for(*f) {
            if !names.contains(n) {
                names.push(n);
            }
        }
    }
    let runs_dir = opts.out.join("runs");
    std::fs::create_dir_all(&runs_dir)
        .with_context(|| format!("cannot create {}", runs_dir.display()))?;
    let specs: Vec<(RunSpec, DropConfig)> = names
        .iter()
        .map(|n| {
            let s = plan.run(n);
            let c = config(&s, opts.threads)?;
            Ok((s, c))
        })
        .collect::<anyhow::Result<_>>()?;
    let cost = |c: &DropConfig| estimated_particles(c) * estimated_steps(c);
    let todo: Vec<&(RunSpec, DropConfig)> = specs
        .iter()
        .filter(|(s, c)| !completed(&runs_dir.join(&s.name), c))
        .collect();
    let total_cost: f64 = todo.iter().map(|(_, c)| cost(c)).sum();
    // a conservative first guess of the speed, replaced by the measured one
    let mut rate = 4.0e5;
    eprintln!(
        "reproduce drop{}: {} runs ({} already done), ~{:.2e} particle-steps, first estimate {:.0} min",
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
            "[{}/{}] {}: R/Δx = {}, {} ({}), ~{:.0} steps; remaining ~{:.1} min",
            k + 1,
            todo.len(),
            spec.name,
            cfg.resolution,
            spec.sets.join(" "),
            if cfg.integrator == crate::integrate::IntegratorKind::Rk4 {
                "rk4"
            } else {
                "symplectic"
            },
            estimated_steps(cfg),
            (total_cost - done_cost) / rate / 60.0
        );
        let ro = RunOptions {
            out: dir.clone(),
            quiet: true,
            particles_csv: spec.particles_csv,
        };
        let s: Summary = run_drop(cfg, &ro).with_context(|| format!("run {}", spec.name))?;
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
        "# Drop study{}: measured values\n\n| figure | curve | final | min | max |\n|---|---|---|---|---|",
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
        }
    }
}

/// (t/T, value) of a quantity of a run.
fn series(dir: &Path, q: Quantity) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("summary.json"))
            .with_context(|| format!("cannot read {}", dir.join("summary.json").display()))?,
    )?;
    let period = summary["time_unit"]
        .as_f64()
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
        Quantity::A | Quantity::AExact => v,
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
    let rl = |r: u32| format!("R/Δx = {r}");
    let q = if plan.quick { " (quick)" } else { "" };
    let (file, title, ylabel, curves): (&str, String, &str, Vec<Curve>) = match fig {
        1 => return draw_particles(plan, runs, out, report),
        2 => (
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
        3 => (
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
        4 => (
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
        5 => (
            "fig05_e_m_resolution",
            format!("Fig. 5: mechanical energy, δ-SPH{q}"),
            "E_M/E_M0 − 1",
            vec![
                curve(&rl(lo), "delta_lo", EmRel),
                curve(&rl(mid), "delta_mid", EmRel),
                curve(&rl(hi), "delta_hi", EmRel),
            ],
        ),
        6 => (
            "fig06_e_c_resolution",
            format!("Fig. 6: compressible energy, δ-SPH{q}"),
            "(E_C − E_C0)/E_M0",
            vec![
                curve(&rl(lo), "delta_lo", EcRel),
                curve(&rl(mid), "delta_mid", EcRel),
                curve(&rl(hi), "delta_hi", EcRel),
            ],
        ),
        7 => (
            "fig07_standard_e_m",
            format!("Fig. 7: mechanical energy, standard SPH, CFL = 2, R/Δx = {hi}{q}"),
            "E_M/E_M0 − 1",
            vec![curve("standard SPH", "std2_hi", EmRel)],
        ),
        8 => (
            "fig08_standard_e_tot",
            format!("Fig. 8: total energy, standard SPH, CFL = 2{q}"),
            "(E_tot − E_tot0)/E_M0",
            vec![
                curve(&rl(lo), "std2_lo", EtotRel),
                curve(&rl(mid), "std2_mid", EtotRel),
                curve(&rl(hi), "std2_hi", EtotRel),
            ],
        ),
        9 => (
            "fig09_standard_cfl01",
            format!("Fig. 9: standard SPH, CFL = 0.1, R/Δx = {mid}{q}"),
            "energy / E_M0",
            vec![
                curve("E_M/E_M0 − 1", "std01_mid", EmRel),
                curve("(E_C − E_C0)/E_M0", "std01_mid", EcRel),
                curve("(E_tot − E_tot0)/E_M0", "std01_mid", EtotRel),
            ],
        ),
        10 => (
            "fig10_standard_cfl01_e_c",
            format!("Fig. 10: compressible energy, standard SPH, CFL = 0.1{q}"),
            "(E_C − E_C0)/E_M0",
            vec![
                curve(&rl(lo), "std01_lo", EcRel),
                curve(&rl(mid), "std01_mid", EcRel),
                curve(&rl(hi), "std01_hi", EcRel),
            ],
        ),
        11 => (
            "fig11_rk4_vs_symplectic",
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
        _ => bail!("no figure {fig}"),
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
    let mut csv = String::from("series,t_over_T,value\n");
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
        let color = if c.label == "analytic" {
            plotters::style::BLACK
        } else {
            COLORS[k % COLORS.len()]
        };
        let mut s = Series::new(&c.label, t, y, color);
        s.dashed = c.dashed;
        series_list.push(s);
    }
    let png = out.join(format!("{file}.png"));
    line_chart(&png, &title, "t / T", ylabel, &series_list)?;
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
