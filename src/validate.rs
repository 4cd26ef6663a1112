//! `deltasph validate`: the gravity cases with walls (docs/physics.md §10) and the lid-driven
//! cavity (§16) against their analytic, experimental or benchmark references, one figure, one
//! CSV and one table row each, and
//! `validation_summary.md` with measured against reference. Runs go to `OUT/runs/NAME/`;
//! completed runs with the same configuration are not recomputed.

use crate::cases::dam_break_3d::{S1_PLATEAU, SENSORS};
use crate::cases::gravity::DAM_WALL_SENSORS;
use crate::cases::gravity::{
    MARTIN_MOYCE, hydrostatic_pressure, hydrostatic_side_force, interpolate, martin_moyce_offset,
    martin_moyce_speed_ratio, standing_wave_omega,
};
use crate::cases::registry::{CaseConfig, load};
use crate::io::config::parse_overrides;
use crate::io::write_atomic;
use crate::plot::{COLORS, ChartOptions, Series, Table, line_chart, line_chart_with};
use crate::run::{RunOptions, run_case};
use anyhow::{Context, bail};
use plotters::style::{BLACK, RGBColor};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The validation cases, in the order they run.
pub const CASES: &[&str] = &[
    "hydrostatic_tank",
    "standing_wave",
    "dam_break",
    "dam_break_wall",
    "dam_break_3d",
    "lid_driven_cavity",
];

pub struct ValidateOptions {
    pub out: PathBuf,
    pub quick: bool,
    /// Only this case.
    pub case: Option<String>,
    pub threads: usize,
}

/// One run of a validation case: its directory name and `--set` overrides.
struct Spec {
    name: String,
    case: &'static str,
    sets: Vec<String>,
}

fn specs(case: &'static str, quick: bool) -> Vec<Spec> {
    let res = |full: u32, q: u32| format!("resolution={}", if quick { q } else { full });
    let spec = |name: &str, sets: Vec<String>| Spec {
        name: name.into(),
        case,
        sets,
    };
    let period = 2.0 * PI / standing_wave_omega(1.0, 1.0);
    match case {
        "hydrostatic_tank" => vec![spec("hydrostatic_tank", vec![res(40, 20)])],
        "standing_wave" => vec![
            spec(
                "standing_wave",
                vec![res(80, 40), format!("t_end={}", 4.0 * period)],
            ),
            spec(
                "standing_wave_viscous",
                vec![
                    res(80, 40),
                    format!("t_end={}", 2.0 * period),
                    "nu=0.001".into(),
                ],
            ),
        ],
        "dam_break" => vec![spec("dam_break", vec![res(80, 20)])],
        "dam_break_wall" => vec![spec("dam_break_wall", vec![res(80, 20)])],
        "dam_break_3d" => vec![spec("dam_break_3d", vec![res(30, 12)])],
        "lid_driven_cavity" => vec![spec("lid_driven_cavity", vec![res(50, 20)])],
        _ => unreachable!(),
    }
}

fn config(spec: &Spec, threads: usize) -> anyhow::Result<CaseConfig> {
    let o = parse_overrides(&spec.sets, Some(threads))?;
    Ok(load(spec.case, &o)?)
}

/// Measured against reference: one line of the summary table, with the check's tolerance and
/// its verdict (None: a number shown beside the checks, not a check).
struct Row {
    case: String,
    quantity: String,
    reference: String,
    measured: String,
    tolerance: String,
    pass: Option<bool>,
}

/// A row that is shown, not checked.
fn row(case: &str, quantity: &str, reference: String, measured: String) -> Row {
    Row {
        case: case.into(),
        quantity: quantity.into(),
        reference,
        measured,
        tolerance: "—".into(),
        pass: None,
    }
}

/// A checked row: `value` must lie in `bounds` (inclusive; NaN fails), the tolerance of
/// docs/validation.md, "The checks and their tolerances".
fn checked(
    case: &str,
    quantity: &str,
    reference: String,
    measured: String,
    value: f64,
    (lo, hi): (f64, f64),
) -> Row {
    let tolerance = match (lo.is_finite(), hi.is_finite()) {
        (true, true) if lo == hi => format!("= {}", fmt_bound(lo)),
        (true, true) => format!("[{}, {}]", fmt_bound(lo), fmt_bound(hi)),
        (false, true) => format!("≤ {}", fmt_bound(hi)),
        (true, false) => format!("≥ {}", fmt_bound(lo)),
        (false, false) => "any".into(),
    };
    Row {
        case: case.into(),
        quantity: quantity.into(),
        reference,
        measured,
        tolerance,
        pass: Some(value >= lo && value <= hi),
    }
}

/// A tolerance's bound as the table shows it (short: 0.05, 1e-3, 2.6).
fn fmt_bound(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-2 || v.abs() >= 1e4) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The bounds of a check: those of the full resolutions, or the looser ones of `--quick`.
fn bounds(quick: bool, full: (f64, f64), quick_bounds: (f64, f64)) -> (f64, f64) {
    if quick { quick_bounds } else { full }
}

/// The checks of a validation that failed (`deltasph validate` exits with 1 when there is
/// one): the table in `validation_summary.md` and on the terminal names them.
#[derive(Debug, thiserror::Error)]
#[error(
    "{failed} of {checks} validation checks failed (the FAIL rows of {summary}; tolerances: \
     docs/validation.md, \"The checks and their tolerances\"): {names}"
)]
pub struct ValidationFailed {
    pub failed: usize,
    pub checks: usize,
    pub summary: String,
    pub names: String,
}

fn summary(dir: &Path) -> anyhow::Result<serde_json::Value> {
    let p = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    Ok(serde_json::from_str(&text)?)
}

/// Write a CSV of named columns (the data behind a figure).
fn write_columns(path: &Path, names: &[&str], cols: &[Vec<f64>]) -> anyhow::Result<()> {
    let mut s = names.join(",");
    s.push('\n');
    let n = cols.iter().map(|c| c.len()).max().unwrap_or(0);
    for k in 0..n {
        let line: Vec<String> = cols
            .iter()
            .map(|c| c.get(k).map(|v| format!("{v:e}")).unwrap_or_default())
            .collect();
        s.push_str(&line.join(","));
        s.push('\n');
    }
    write_atomic(path, s.as_bytes()).with_context(|| format!("cannot write {}", path.display()))
}

/// Run the validation cases and write figures, CSVs and the summary; returns the files written
/// and, if a check failed, the failure (the CLI prints the files, then exits with 1).
pub fn validate(
    opts: &ValidateOptions,
) -> anyhow::Result<(Vec<PathBuf>, Option<ValidationFailed>)> {
    let cases: Vec<&'static str> = match &opts.case {
        Some(c) => match CASES.iter().find(|n| *n == c) {
            Some(n) => vec![*n],
            None => bail!(
                "--case {c}: not a validation case (allowed: {})",
                CASES.join(", ")
            ),
        },
        None => CASES.to_vec(),
    };
    let runs = opts.out.join("runs");
    std::fs::create_dir_all(&runs).with_context(|| format!("cannot create {}", runs.display()))?;
    let mut files = Vec::new();
    let mut rows = Vec::new();
    for case in cases {
        for spec in specs(case, opts.quick) {
            let cfg = config(&spec, opts.threads)?;
            let dir = runs.join(&spec.name);
            if crate::reproduce::completed(&dir, &cfg) {
                crate::io::eprint_line(&format!("{}: done already", spec.name));
                continue;
            }
            crate::io::eprint_line(&format!(
                "{}: {} {}",
                spec.name,
                spec.case,
                spec.sets.join(" ")
            ));
            let ro = RunOptions {
                out: dir.clone(),
                quiet: true,
                particles_csv: spec.case == "hydrostatic_tank",
                snapshot_times: vec![],
            };
            let s = run_case(&cfg, &ro).with_context(|| format!("run {}", spec.name))?;
            crate::io::eprint_line(&format!(
                "  {}: {} particles, {} steps, {:.1} s",
                s.status, s.particles, s.steps, s.wall_s
            ));
        }
        let fig_dir = opts.out.join(case);
        std::fs::create_dir_all(&fig_dir)
            .with_context(|| format!("cannot create {}", fig_dir.display()))?;
        let q = opts.quick;
        match case {
            "hydrostatic_tank" => tank(&runs, &fig_dir, &mut files, &mut rows, q)?,
            "standing_wave" => wave(&runs, &fig_dir, &mut files, &mut rows, q)?,
            "dam_break" => dam(&runs, &fig_dir, &mut files, &mut rows, q)?,
            "dam_break_wall" => dam_wall(&runs, &fig_dir, &mut files, &mut rows, q)?,
            "dam_break_3d" => dam_3d(&runs, &fig_dir, &mut files, &mut rows, q)?,
            "lid_driven_cavity" => cavity(&runs, &fig_dir, &mut files, &mut rows, q)?,
            _ => unreachable!(),
        }
    }
    let mut md = String::from("# Validation summary (deltasph validate");
    if opts.quick {
        md.push_str(" --quick");
    }
    md.push_str(")\n\nMeasured against the reference of each gravity case with walls ");
    md.push_str("(docs/physics.md §10; docs/validation.md discusses the differences) and of the ");
    md.push_str("lid-driven cavity (Ghia, Ghia & Shin 1982; docs/physics.md §16). Each check ");
    md.push_str("passes when the measured value lies within its tolerance (docs/validation.md, ");
    md.push_str("\"The checks and their tolerances\"");
    if opts.quick {
        md.push_str("; `--quick` has looser bounds at its lower resolutions");
    }
    md.push_str("); a row with no tolerance is shown, not checked.\n\n");
    md.push_str("| case | quantity | reference | measured | tolerance | verdict |\n");
    md.push_str("|---|---|---|---|---|---|\n");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            r.case,
            r.quantity.replace('|', "\\|"),
            r.reference.replace('|', "\\|"),
            r.measured,
            r.tolerance,
            match r.pass {
                Some(true) => "pass",
                Some(false) => "FAIL",
                None => "—",
            }
        );
    }
    let checks = rows.iter().filter(|r| r.pass.is_some()).count();
    let failed: Vec<&Row> = rows.iter().filter(|r| r.pass == Some(false)).collect();
    let _ = writeln!(md, "\n{} of {checks} checks passed.", checks - failed.len());
    let p = opts.out.join("validation_summary.md");
    write_atomic(&p, md.as_bytes()).with_context(|| format!("cannot write {}", p.display()))?;
    for r in &failed {
        crate::io::eprint_line(&format!(
            "FAIL {}: {} = {} (tolerance {}; reference {})",
            r.case, r.quantity, r.measured, r.tolerance, r.reference
        ));
    }
    let failure = (!failed.is_empty()).then(|| ValidationFailed {
        failed: failed.len(),
        checks,
        summary: p.display().to_string(),
        names: failed
            .iter()
            .map(|r| format!("{}: {}", r.case, r.quantity))
            .collect::<Vec<_>>()
            .join("; "),
    });
    files.push(p);
    Ok((files, failure))
}

/// The checks every case has: the run's status, its budget, its put-back particles (`leak_free`:
/// the tank and the wave, where none is put back; elsewhere the run's own bound
/// [`crate::run::SUSPECT_PUT_BACK`] per particle).
fn common_rows(case: &str, s: &serde_json::Value, rows: &mut Vec<Row>, leak_free: bool) {
    let status = s["status"].as_str().unwrap_or("missing");
    rows.push(Row {
        pass: Some(status == "completed"),
        tolerance: "completed".into(),
        ..row(
            case,
            "the run's status (summary.json)",
            "completed".into(),
            status.into(),
        )
    });
    let drift = s["e_tot_drift_over_e_m0"].as_f64().unwrap_or(f64::NAN);
    rows.push(checked(
        case,
        "|E_tot − E_tot0|/E_m0 at the end",
        "time-integration error only".into(),
        format!("{drift:.2e}"),
        drift.abs(),
        (0.0, VALIDATE_DRIFT),
    ));
    let (put_back, n) = (
        s["wall_reflections"].as_f64().unwrap_or(f64::NAN),
        s["particles"].as_f64().unwrap_or(f64::NAN),
    );
    let bound = if leak_free {
        0.0
    } else {
        crate::run::SUSPECT_PUT_BACK
    };
    rows.push(checked(
        case,
        "particles put back from behind a wall, per particle",
        "0".into(),
        format!("{put_back} of {n} ({:.3})", put_back / n),
        put_back / n,
        (0.0, bound),
    ));
}

/// |E_tot − E_tot0|/E_m0 a validation run must keep: the budget closes to time-integration
/// level (measured ≤ 1e-4 in every validation run, quick or full: docs/validation.md), ten times
/// tighter than a run's own `suspect` bound.
pub const VALIDATE_DRIFT: f64 = 1e-3;

/// The tank's `pressure_profile.png` from its columns (pressure_profile.csv: y/H, the row means
/// and the exact profile over ρ0gH).
pub fn tank_figure(png: &Path, res: f64, ys: &[f64], ps: &[f64], ex: &[f64]) -> anyhow::Result<()> {
    line_chart(
        png,
        &format!(
            "hydrostatic tank, H/Δx = {res}, t√(g/H) = 20: p(y) (rows of Δx) against the exact profile"
        ),
        "y / H",
        "p / (ρ0 g H)",
        &[
            Series::new("deltasph (row mean)", ys.to_vec(), ps.to_vec(), COLORS[0]),
            Series::new(
                "exact: ρ0c0²[exp(g(H−y)/c0²) − 1]",
                ys.to_vec(),
                ex.to_vec(),
                COLORS[1],
            )
            .dashed(),
        ],
    )
}

/// Redraw the figures of a validation output directory `out` from the CSVs beside them (as
/// committed in docs/validation/, whose runs are not kept): the tank's, the dam break's, the
/// wall impact's and the 3D sensors' figures of the cases in `res`, each titled with its
/// resolution there. The CSVs are read, never written. Returns the figures written.
pub fn redraw(out: &Path, res: &[(&str, f64)]) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for &(case, r) in res {
        let dir = out.join(case);
        let png = match case {
            "hydrostatic_tank" => {
                let c = Table::read(&dir.join("pressure_profile.csv"))?;
                let png = dir.join("pressure_profile.png");
                tank_figure(
                    &png,
                    r,
                    &c.col("y_over_H")?,
                    &c.col("p_over_rho0gH")?,
                    &c.col("p_exact_over_rho0gH")?,
                )?;
                png
            }
            "dam_break" => {
                let c = Table::read(&dir.join("front.csv"))?;
                let png = dir.join("front.png");
                front_figure(&png, r, &c.col("T")?, &c.col("Z")?)?;
                png
            }
            "dam_break_wall" => {
                let c = Table::read(&dir.join("pressure.csv"))?;
                let png = dir.join("pressure_P1.png");
                let t = c.col("t_sqrt_g_over_H")?;
                // (a table of before the sensor at 0.2H has none)
                let low = c.col("p_P1_at_0.2H").ok();
                wall_figure(
                    &png,
                    r,
                    &t,
                    &c.col("p_P1")?,
                    &c.col("p_P2")?,
                    low.as_deref(),
                )?;
                png
            }
            "dam_break_3d" => {
                let c = Table::read(&dir.join("pressure_sensors.csv"))?;
                let png = dir.join("pressure_sensors.png");
                let (mut raw, mut med) = (vec![], vec![]);
                for k in 1..=4 {
                    raw.push(c.col(&format!("p_S{k}"))?);
                    med.push(c.col(&format!("p_S{k}_median"))?);
                }
                sensors_figure(&png, r, &c.col("t_sqrt_g_over_H")?, &raw, &med)?;
                png
            }
            _ => bail!("{case}: no figure to redraw from its CSV"),
        };
        files.push(png);
    }
    Ok(files)
}

fn tank(
    runs: &Path,
    out: &Path,
    files: &mut Vec<PathBuf>,
    rows: &mut Vec<Row>,
    quick: bool,
) -> anyhow::Result<()> {
    let dir = runs.join("hydrostatic_tank");
    let s = summary(&dir)?;
    let c0 = s["parameters"]["c0_factor"].as_f64().unwrap_or(10.0);
    let hh = s["parameters"]["H"].as_f64().unwrap_or(1.0);
    let res = s["parameters"]["resolution"].as_f64().unwrap_or(20.0);
    let g = s["parameters"]["g"].as_f64().unwrap_or(1.0);
    let rho0 = s["parameters"]["rho0"].as_f64().unwrap_or(1.0);
    let h_over_dx = s["parameters"]["h_over_dx"].as_f64().unwrap_or(2.0);
    let (dx, scale) = (hh / res, rho0 * g * hh);
    let (h, c0) = (h_over_dx * dx, c0 * (g * hh).sqrt());
    let fin = Table::read(&dir.join("particles_final.csv"))?;
    let (y, p) = (fin.col("y")?, fin.col("p")?);
    // row averages of p(y)
    let (mut ys, mut ps, mut ex) = (vec![], vec![], vec![]);
    let mut worst: f64 = 0.0;
    let rows_n = (hh / dx).round() as usize;
    for k in 0..rows_n {
        let idx: Vec<usize> = (0..y.len())
            .filter(|&i| y[i] >= k as f64 * dx && y[i] < (k + 1) as f64 * dx)
            .collect();
        if idx.is_empty() {
            continue;
        }
        let ym = idx.iter().map(|&i| y[i]).sum::<f64>() / idx.len() as f64;
        let pm = idx.iter().map(|&i| p[i]).sum::<f64>() / idx.len() as f64;
        let e = hydrostatic_pressure(ym, hh, g, rho0, c0);
        if ym < hh - 2.0 * h {
            worst = worst.max((pm - e).abs() / scale);
        }
        ys.push(ym / hh);
        ps.push(pm / scale);
        ex.push(e / scale);
    }
    let png = out.join("pressure_profile.png");
    tank_figure(&png, res, &ys, &ps, &ex)?;
    files.push(png);
    let csv = out.join("pressure_profile.csv");
    write_columns(
        &csv,
        &["y_over_H", "p_over_rho0gH", "p_exact_over_rho0gH"],
        &[ys, ps, ex],
    )?;
    files.push(csv);
    let pr = Table::read(&dir.join("probes.csv"))?;
    let umax = pr.col("max_speed")?.into_iter().fold(0.0, f64::max) / (g * hh).sqrt();
    let pf = *pr.col("p_floor")?.last().unwrap_or(&f64::NAN) / scale;
    let p0 = hydrostatic_pressure(0.0, hh, g, rho0, c0) / scale;
    let c = "hydrostatic_tank";
    rows.push(checked(
        c,
        "max |p − p_exact|/(ρ0gH) below H − 2h",
        "0".into(),
        format!("{worst:.2e}"),
        worst,
        (0.0, 0.01),
    ));
    rows.push(checked(
        c,
        "floor probe p/(ρ0gH) at the end, relative to the exact",
        format!("{p0:.6}"),
        format!("{pf:.6} ({:+.2e})", pf / p0 - 1.0),
        (pf / p0 - 1.0).abs(),
        (0.0, 2e-3),
    ));
    rows.push(checked(
        c,
        "max |u|/√(gH) over the run",
        "0 (at rest)".into(),
        format!("{umax:.2e}"),
        umax,
        (0.0, 1e-2),
    ));
    // the force on the walls at the end (wall_forces.csv): the floor carries the weight, a
    // side wall ∫p dy of the exact profile
    let wf = Table::read(&dir.join("wall_forces.csv"))?;
    let last = |k: &str| -> anyhow::Result<f64> { Ok(*wf.col(k)?.last().unwrap_or(&f64::NAN)) };
    let weight = fin.col("m")?.iter().sum::<f64>() * g;
    let side = hydrostatic_side_force(hh, g, rho0, c0);
    let floor = last("y0_Fy")? / weight;
    rows.push(checked(
        c,
        "floor force / weight Σm g (wall_forces.csv), + 1",
        "−1".into(),
        format!("{floor:.5}"),
        (floor + 1.0).abs(),
        (0.0, 5e-3),
    ));
    let (left, right) = (last("x0_Fx")? / side, last("x1_Fx")? / side);
    rows.push(checked(
        c,
        "side-wall forces / ∫p_exact dy (left, right), largest |∓1 − F|",
        "−1, +1".into(),
        format!("{left:.5}, {right:.5}"),
        (left + 1.0).abs().max((right - 1.0).abs()),
        (0.0, 5e-3),
    ));
    let _ = quick; // the tank's tolerances hold at both resolutions
    common_rows(c, &s, rows, true);
    Ok(())
}

fn wave(
    runs: &Path,
    out: &Path,
    files: &mut Vec<PathBuf>,
    rows: &mut Vec<Row>,
    quick: bool,
) -> anyhow::Result<()> {
    let omega = standing_wave_omega(1.0, 1.0);
    let period = 2.0 * PI / omega;
    let (k, e0) = (PI, 0.1f64.powi(2) * 2.0 / 16.0);
    let mut series = vec![];
    let mut cols = vec![];
    for (name, nu, color) in [
        ("standing_wave", 0.0, COLORS[0]),
        ("standing_wave_viscous", 0.001, COLORS[2]),
    ] {
        let dir = runs.join(name);
        let e = Table::read(&dir.join("energy.csv"))?;
        let t = e.col("t")?;
        let em = e.col("E_m")?;
        let ec = e.col("E_c")?;
        // the wave's energy: E0 less the mechanical energy lost (E_C's share returned)
        let ew: Vec<f64> = (0..t.len())
            .map(|i| (e0 - (em[0] - em[i]) + (ec[i] - ec[0])) / e0)
            .collect();
        let tt: Vec<f64> = t.iter().map(|t| t / period).collect();
        series.push(Series::new(
            &format!("deltasph, ν = {nu}"),
            tt.clone(),
            ew.clone(),
            color,
        ));
        if nu > 0.0 {
            let lamb: Vec<f64> = t.iter().map(|t| (-4.0 * nu * k * k * t).exp()).collect();
            series.push(
                Series::new(
                    "Lamb: exp(−4νk²t), ν = 0.001",
                    tt.clone(),
                    lamb.clone(),
                    COLORS[1],
                )
                .dashed(),
            );
            let qn = e.col("Q_nu")?;
            let n = t.len() - 1;
            let lamb_q = e0 * (1.0 - (-4.0 * nu * k * k * t[n]).exp());
            rows.push(checked(
                "standing_wave",
                &format!(
                    "Q_ν / (E0(1 − e^(−4νk²t))) at t = {:.1}T, Re = 1000",
                    t[n] / period
                ),
                "1 (Lamb)".into(),
                format!("{:.3}", qn[n] / lamb_q),
                qn[n] / lamb_q,
                (0.9, 1.1),
            ));
            cols.push(tt.clone());
            cols.push(ew.clone());
            cols.push(lamb);
        } else {
            // the period from eta_left's zero crossings
            let pr = Table::read(&dir.join("probes.csv"))?;
            let (tp, eta) = (pr.col("t")?, pr.col("eta_left")?);
            let mut z = vec![];
            for i in 4..tp.len() {
                if (eta[i - 1] < 0.0) != (eta[i] < 0.0) {
                    z.push(tp[i - 1] + (tp[i] - tp[i - 1]) * (-eta[i - 1]) / (eta[i] - eta[i - 1]));
                }
            }
            let measured = if z.len() >= 2 {
                2.0 * (z[z.len() - 1] - z[0]) / (z.len() - 1) as f64
            } else {
                f64::NAN
            };
            rows.push(checked(
                "standing_wave",
                "period T√(g/H) (ε = 0.1, from η(0, t) zero crossings), relative",
                format!("{period:.4} (linear theory)"),
                format!("{measured:.4} ({:+.2}%)", 100.0 * (measured / period - 1.0)),
                (measured / period - 1.0).abs(),
                (0.0, 0.01),
            ));
            let s = summary(&dir)?;
            let n = t.len() - 1;
            let q = e.col("Q_delta")?;
            rows.push(checked(
                "standing_wave",
                &format!("inviscid: Q_δ/E0 after {:.1} periods", t[n] / period),
                "0 (numerical dissipation only)".into(),
                format!("{:.2e}", q[n] / e0),
                q[n] / e0,
                bounds(quick, (0.0, 0.03), (0.0, 0.1)),
            ));
            common_rows("standing_wave", &s, rows, true);
            cols.insert(0, tt.clone());
            cols.insert(1, ew.clone());
        }
    }
    let png = out.join("energy_decay.png");
    line_chart(
        &png,
        "standing wave, ε = 0.1, tank 2H: wave energy / E0 against Lamb's viscous decay",
        "t / T  (T = 2π/ω, linear theory)",
        "wave energy / E0",
        &series,
    )?;
    files.push(png);
    let csv = out.join("energy_decay.csv");
    write_columns(
        &csv,
        &[
            "t_over_T_inviscid",
            "E_over_E0_inviscid",
            "t_over_T_viscous",
            "E_over_E0_viscous",
            "lamb",
        ],
        &cols,
    )?;
    files.push(csv);
    Ok(())
}

/// The dam break's `front.png` from its columns (front.csv: T, Z): the front against Martin &
/// Moyce's points, the same points at T − ΔT with the fitted start delay, the Ritter bound.
pub fn front_figure(png: &Path, res: f64, t: &[f64], z: &[f64]) -> anyhow::Result<()> {
    let (mt, mz): (Vec<f64>, Vec<f64>) = MARTIN_MOYCE.iter().cloned().unzip();
    let ritter: Vec<f64> = t.iter().map(|t| 1.0 + 2.0 * t).collect();
    // the references of the checks: Martin & Moyce's points, the same points at T − ΔT with
    // the fitted start delay, the Ritter bound
    let (delay, _) = martin_moyce_offset(t, z);
    let mm = Series::new(
        "Martin & Moyce (1952), n² = 2",
        mt.clone(),
        mz.clone(),
        COLORS[1],
    )
    .markers();
    let shifted = Series::new(
        &format!("Martin & Moyce at T − ΔT, the fitted start delay ΔT = {delay:.3}"),
        mt.iter().map(|t| t - delay).collect(),
        mz,
        COLORS[4],
    )
    .markers()
    .thin();
    line_chart(
        png,
        &format!("dam break, a/Δx = {res}, column a × 2a: front Z = x/a against T = t√(2g/a)"),
        "T = t √(2g/a)",
        "Z = x_front / a",
        &[
            Series::new(
                "deltasph (δ-SPH, free slip)",
                t.to_vec(),
                z.to_vec(),
                COLORS[0],
            ),
            mm,
            shifted,
            Series::new("Ritter bound Z = 1 + 2T", t.to_vec(), ritter, COLORS[5]).dashed(),
        ],
    )?;
    Ok(())
}

fn dam(
    runs: &Path,
    out: &Path,
    files: &mut Vec<PathBuf>,
    rows: &mut Vec<Row>,
    quick: bool,
) -> anyhow::Result<()> {
    let dir = runs.join("dam_break");
    let s = summary(&dir)?;
    let pr = Table::read(&dir.join("probes.csv"))?;
    let t: Vec<f64> = pr.col("t")?.iter().map(|t| t * 2f64.sqrt()).collect();
    let z = pr.col("front_x")?;
    let png = out.join("front.png");
    let res = s["parameters"]["resolution"].as_f64().unwrap_or(0.0);
    front_figure(&png, res, &t, &z)?;
    files.push(png);
    let csv = out.join("front.csv");
    write_columns(&csv, &["T", "Z"], &[t.clone(), z.clone()])?;
    files.push(csv);
    for &(tm, zm) in MARTIN_MOYCE
        .iter()
        .filter(|(tm, _)| [0.84, 1.43, 1.98, 2.51, 2.83].contains(tm))
    {
        let zi = interpolate(&t, &z, tm).unwrap_or(f64::NAN);
        rows.push(checked(
            "dam_break",
            &format!("front Z at T = {tm}, Z/Z_MM − 1 (the known lead: a start delay)"),
            format!("{zm} (Martin & Moyce)"),
            format!("{zi:.3} ({:+.1}%)", 100.0 * (zi / zm - 1.0)),
            zi / zm - 1.0,
            (0.0, 0.25),
        ));
    }
    let (delay, err) = martin_moyce_offset(&t, &z);
    rows.push(checked(
        "dam_break",
        "the experiment's start delay ΔT fitted (its gate)",
        "a delay of the gate's opening".into(),
        format!("ΔT = {delay:.3}"),
        delay,
        (0.15, 0.4),
    ));
    rows.push(checked(
        "dam_break",
        "with ΔT fitted: max |Z/Z_MM − 1| over T ∈ [0.8, 3]",
        "0".into(),
        format!("{:.1}%", 100.0 * err),
        err,
        (0.0, 0.04),
    ));
    let speed = martin_moyce_speed_ratio(&t, &z);
    rows.push(checked(
        "dam_break",
        "mean front speed from Z = 1.67 to 3.44 over Martin & Moyce's (T = 1.43 → 2.83)",
        "1".into(),
        format!("{speed:.3}"),
        speed,
        (0.95, 1.05),
    ));
    let _ = quick; // the dam break's tolerances hold at both resolutions
    common_rows("dam_break", &s, rows, false);
    Ok(())
}

/// The wall impact's `pressure_P1.png` from its columns (pressure.csv: t√(g/H), P1, P2 and,
/// `low`, P1 read at 0.2H): the raw P1 samples behind their running median, P2's median, P1 at
/// 0.2H with Buchner's measured P1 and Zhou et al.'s numbers of the checks, the 2D peers' band
/// at 0.2667H (docs/physics.md §10).
pub fn wall_figure(
    png: &Path,
    res: f64,
    t: &[f64],
    p1: &[f64],
    p2: &[f64],
    low: Option<&[f64]>,
) -> anyhow::Result<()> {
    let (m1, m2) = (
        running_median(t, p1, MEDIAN_HALF),
        running_median(t, p2, MEDIAN_HALF),
    );
    let m0 = low.map(|p| running_median(t, p, MEDIAN_HALF));
    let (et, ep) = buchner_p1()?;
    let [h1, h2, h0] = DAM_WALL_SENSORS;
    let refs = zhou_p1_references();
    // the frame holds the filtered signals and the references; the raw samples' impact spikes
    // are clipped at it (their extremes in the legend)
    let mut filtered: Vec<&[f64]> = vec![&m1, &m2];
    if let Some(m0) = &m0 {
        filtered.push(m0);
    }
    let range = frame_of(&filtered, &[&ep, &[ZHOU_P1_PEAK]]);
    let mut series = vec![
        raw_series(
            &format!("P1 (y = {h1}H), raw samples"),
            t,
            p1,
            LIGHT_BLUE,
            range,
        ),
        filtered_series(
            &format!("P1 (y = {h1}H), {MEDIAN_LABEL}"),
            t,
            &m1,
            COLORS[0],
            range,
        ),
        filtered_series(
            &format!("P2 (y = {h2}H), {MEDIAN_LABEL}"),
            t,
            &m2,
            COLORS[2],
            range,
        ),
        Series::new(BUCHNER_LABEL, et, ep, COLORS[1]),
        Series::new(
            &format!(
                "2D codes at y = {h1}H: {:.2}–{:.2} over [{}, {}] (TrixiParticles, De Courcy et al. 2024)",
                PEERS_P1_PLATEAU.0, PEERS_P1_PLATEAU.1, PEERS_P1_WINDOW.0, PEERS_P1_WINDOW.1
            ),
            vec![PEERS_P1_WINDOW.0, PEERS_P1_WINDOW.1],
            vec![0.5 * (PEERS_P1_PLATEAU.0 + PEERS_P1_PLATEAU.1); 2],
            COLORS[0],
        )
        .dashed(),
    ];
    if let Some(m0) = &m0 {
        series.push(filtered_series(
            &format!("P1 read at y = {h0}H (against the experiment), {MEDIAN_LABEL}"),
            t,
            m0,
            COLORS[3],
            range,
        ));
    }
    series.extend(refs);
    line_chart_with(
        png,
        &format!(
            "dam break against a wall (Zhou et al. 1999), H/Δx = {res}: wall pressure at P1 and \
             P2 against the measured P1"
        ),
        "t √(g/H)",
        "p / (ρ0 g H)",
        &series,
        &ChartOptions {
            x_range: Some((t[0], t[t.len() - 1])),
            y_range: Some(range),
        },
    )?;
    Ok(())
}

fn dam_wall(
    runs: &Path,
    out: &Path,
    files: &mut Vec<PathBuf>,
    rows: &mut Vec<Row>,
    quick: bool,
) -> anyhow::Result<()> {
    let dir = runs.join("dam_break_wall");
    let s = summary(&dir)?;
    let pr = Table::read(&dir.join("probes.csv"))?;
    let t = pr.col("t")?;
    let (p1, p2, p0) = (pr.col("p_P1")?, pr.col("p_P2")?, pr.col("p_P1_at_0.2H")?);
    let res = s["parameters"]["resolution"].as_f64().unwrap_or(0.0);
    let png = out.join("pressure_P1.png");
    wall_figure(&png, res, &t, &p1, &p2, Some(&p0))?;
    files.push(png);
    let csv = out.join("pressure.csv");
    write_columns(
        &csv,
        &["t_sqrt_g_over_H", "p_P1", "p_P2", "p_P1_at_0.2H"],
        &[t.clone(), p1.clone(), p2.clone(), p0.clone()],
    )?;
    files.push(csv);
    let arrival = first_above(&t, &p1, 0.05);
    // the peak of the running median over ±0.05 (the sensor's one-sample impact spikes, tens
    // of ρ0gH, are not a resolved peak: the raw maximum is shown beside it)
    let in_window = |v: &[f64]| -> f64 {
        t.iter()
            .zip(v)
            .filter(|(t, _)| **t >= arrival && **t <= arrival + 1.0)
            .map(|(_, p)| *p)
            .fold(f64::NAN, f64::max)
    };
    // the experiment's peak and plateau are compared at 0.2H, where 2D codes meet them; at
    // the experiment's 0.2667H with the 2D codes (docs/physics.md §10)
    let (peak, raw_peak) = (
        in_window(&running_median(&t, &p0, MEDIAN_HALF)),
        in_window(&p0),
    );
    let mean = window_mean(&t, &p0, 3.5, 5.5);
    let peers = window_mean(&t, &p1, PEERS_P1_WINDOW.0, PEERS_P1_WINDOW.1);
    let c = "dam_break_wall";
    rows.push(checked(
        c,
        "P1: first arrival t√(g/H) (p > 0.05ρ0gH)",
        format!("≈ {ZHOU_P1_ARRIVAL} (Zhou et al. 1999)"),
        format!("{arrival:.3}"),
        arrival,
        (2.4, 2.6),
    ));
    rows.push(checked(
        c,
        "P1 read at 0.2H: first peak p/(ρ0gH) within 1 of arrival (running median over ±0.05)",
        format!("≈ {ZHOU_P1_PEAK} (Zhou et al. 1999)"),
        format!("{peak:.3} (raw samples: {raw_peak:.3})"),
        peak,
        (0.35, 1.4),
    ));
    rows.push(checked(
        c,
        "P1 read at 0.2H: mean p/(ρ0gH) over t√(g/H) ∈ [3.5, 5.5]",
        format!("≈ {ZHOU_P1_PLATEAU} (plateau, Zhou et al. 1999)"),
        format!("{mean:.3}"),
        mean,
        (0.5, 0.6),
    ));
    rows.push(checked(
        c,
        &format!(
            "P1 at 0.2667H: mean p/(ρ0gH) over t√(g/H) ∈ [{}, {}]",
            PEERS_P1_WINDOW.0, PEERS_P1_WINDOW.1
        ),
        format!(
            "{:.2}–{:.2} (2D codes: TrixiParticles, De Courcy et al. 2024)",
            PEERS_P1_PLATEAU.0, PEERS_P1_PLATEAU.1
        ),
        format!("{peers:.3}"),
        peers,
        (0.32, 0.42),
    ));
    let _ = quick; // the same tolerances at both resolutions
    common_rows(c, &s, rows, false);
    Ok(())
}

/// The running median of `v` over the samples within ±`half` of each time (the sensors' impact
/// spikes, tens of ρ0gH for a few steps, would hide the rest of the curve; the CSV keeps the
/// raw values).
/// The cavity's centrelines against Ghia, Ghia & Shin 1982 (Tables I–II, the values in
/// `cases/cavity.rs`): a figure per centreline, the points in a CSV, the largest deviations.
fn cavity(
    runs: &Path,
    out: &Path,
    files: &mut Vec<PathBuf>,
    rows: &mut Vec<Row>,
    quick: bool,
) -> anyhow::Result<()> {
    let dir = runs.join("lid_driven_cavity");
    let s = summary(&dir)?;
    let r = &s["reference"];
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let col = |key: &str, k: usize| -> Vec<f64> {
        r[key]
            .as_array()
            .map(|a| a.iter().map(|p| num(&p[k])).collect())
            .unwrap_or_default()
    };
    let prof = |key: &str| -> Vec<f64> {
        r[key]
            .as_array()
            .map(|a| a.iter().map(num).collect())
            .unwrap_or_default()
    };
    let (pu, pv) = (prof("profile_u"), prof("profile_v"));
    let pts: Vec<f64> = (0..pu.len())
        .map(|k| k as f64 / (pu.len().max(2) - 1) as f64)
        .collect();
    let res = s["parameters"]["resolution"].as_f64().unwrap_or(0.0);
    let re = s["parameters"]["Re"].as_f64().unwrap_or(f64::NAN);
    for (name, key, sph, vertical) in [
        ("centerline_u", "u_centerline", &pu, true),
        ("centerline_v", "v_centerline", &pv, false),
    ] {
        let (c, g, m) = (col(key, 0), col(key, 2), col(key, 1));
        let pair = |label: &str, a: Vec<f64>, b: Vec<f64>, color| {
            if vertical {
                Series::new(label, b, a, color)
            } else {
                Series::new(label, a, b, color)
            }
        };
        let mut gh = pair("Ghia, Ghia & Shin (1982)", c.clone(), g.clone(), COLORS[1]);
        gh.markers = true;
        let png = out.join(format!("{name}.png"));
        let (what, xl, yl) = if vertical {
            ("u(0.5, y)", "u / U", "y / L")
        } else {
            ("v(x, 0.5)", "x / L", "v / U")
        };
        line_chart(
            &png,
            &format!("lid-driven cavity, Re = {re}, L/Δx = {res}: {what}"),
            xl,
            yl,
            &[
                pair(
                    "deltasph (δ-SPH, δ⁺ shifting)",
                    pts.clone(),
                    sph.clone(),
                    COLORS[0],
                ),
                gh,
            ],
        )?;
        files.push(png);
        let csv = out.join(format!("{name}.csv"));
        let coord = if vertical { "y" } else { "x" };
        write_columns(&csv, &[coord, "sph", "ghia"], &[c, m, g])?;
        files.push(csv);
    }
    for (key, what) in [
        ("u_dev_max_over_u", "u(0.5, y)"),
        ("v_dev_max_over_u", "v(x, 0.5)"),
    ] {
        rows.push(checked(
            "lid_driven_cavity",
            &format!("max |{what} − Ghia| / U over Ghia's 17 points"),
            "0 (Ghia, Ghia & Shin 1982)".into(),
            format!("{:.4}", num(&r[key])),
            num(&r[key]),
            bounds(quick, (0.0, 0.03), (0.0, CAVITY_QUICK_DEV)),
        ));
    }
    common_rows("lid_driven_cavity", &s, rows, false);
    Ok(())
}

/// The cavity's largest centreline deviation from Ghia's points allowed by `--quick` (L/Δx =
/// 20, where the full run's 0.03 at L/Δx = 50 is not reached; docs/validation.md).
const CAVITY_QUICK_DEV: f64 = 0.06;

fn running_median(t: &[f64], v: &[f64], half: f64) -> Vec<f64> {
    let (mut lo, mut hi) = (0, 0);
    let mut out = Vec::with_capacity(t.len());
    for i in 0..t.len() {
        while t[lo] < t[i] - half {
            lo += 1;
        }
        while hi < t.len() && t[hi] <= t[i] + half {
            hi += 1;
        }
        let mut w = v[lo..hi].to_vec();
        w.sort_by(f64::total_cmp);
        out.push(w[w.len() / 2]);
    }
    out
}

/// The half-width in t√(g/H) of the running median of the wall sensors (the window ±0.05).
const MEDIAN_HALF: f64 = 0.05;
/// How the figures' legends name that filter.
const MEDIAN_LABEL: &str = "running median over t√(g/H) ± 0.05";

/// Zhou et al. 1999's P1, the numbers the checks compare against (docs/validation.md): the
/// arrival t√(g/H), the first peak and the plateau p/(ρ0gH).
const ZHOU_P1_ARRIVAL: f64 = 2.5;
const ZHOU_P1_PEAK: f64 = 0.7;
const ZHOU_P1_PLATEAU: f64 = 0.55;
/// What 2D weakly compressible SPH codes read at a point probe at the experiment's P1 height
/// 0.2667H over the plateau window (TrixiParticles WCSPH at H/Δx = 40, 80, 400: 0.360, 0.367,
/// 0.376; De Courcy et al. 2024, δ-SPH: 0.378): the plateau falls with height at ≈ 2.6ρ0g
/// near t√(g/H) ≈ 4, and 2D codes meet the experiment's 0.55 near 0.2H (docs/physics.md §10).
const PEERS_P1_PLATEAU: (f64, f64) = (0.36, 0.38);
const PEERS_P1_WINDOW: (f64, f64) = (3.5, 5.0);

/// Buchner 2002's measured P1, digitised by the TrixiParticles.jl authors (source, license and
/// columns: data/experiments/README.md).
const BUCHNER_P1_CSV: &str = include_str!("../data/experiments/buchner2002_P1.csv");
const BUCHNER_LABEL: &str = "P1 measured (Buchner 2002, digitised)";

/// The light colours of raw samples drawn behind their filtered signal.
const LIGHT_BLUE: RGBColor = RGBColor(160, 190, 230);
const LIGHT_ORANGE: RGBColor = RGBColor(245, 200, 140);

/// The measured P1 of the dam break against a wall: (t√(g/H), p/(ρ0gH)), 98 samples.
pub fn buchner_p1() -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let mut lines = BUCHNER_P1_CSV.lines();
    if lines.next().map(str::trim) != Some("time,P1") {
        bail!("data/experiments/buchner2002_P1.csv: the header is not `time,P1`");
    }
    let (mut t, mut p) = (vec![], vec![]);
    for (k, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("buchner2002_P1.csv line {}: `{line}`", k + 2))?;
        let [a, b] = v[..] else {
            bail!("buchner2002_P1.csv line {}: two values expected", k + 2);
        };
        t.push(a);
        p.push(b);
    }
    Ok((t, p))
}

/// Zhou et al.'s P1 numbers as the figure draws them: the arrival (a marker at p = 0), the
/// first peak (over the second after the arrival the check looks at) and the plateau (over the
/// window the check averages).
fn zhou_p1_references() -> Vec<Series> {
    vec![
        Series::new(
            &format!("Zhou et al. (1999): P1 arrival t√(g/H) ≈ {ZHOU_P1_ARRIVAL}"),
            vec![ZHOU_P1_ARRIVAL],
            vec![0.0],
            BLACK,
        )
        .markers(),
        Series::new(
            &format!("Zhou et al. (1999): first peak ≈ {ZHOU_P1_PEAK} within 1 of the arrival"),
            vec![ZHOU_P1_ARRIVAL, ZHOU_P1_ARRIVAL + 1.0],
            vec![ZHOU_P1_PEAK; 2],
            COLORS[4],
        )
        .dashed(),
        Series::new(
            &format!("Zhou et al. (1999): plateau ≈ {ZHOU_P1_PLATEAU}, the mean over [3.5, 5.5]"),
            vec![3.5, 5.5],
            vec![ZHOU_P1_PLATEAU; 2],
            BLACK,
        )
        .dashed(),
    ]
}

/// The y range of a figure: all of `refs` (the references, 0 included), and of each of
/// `signals` (the filtered sensors) the values between its 2% and 98% quantiles (a median
/// keeps an impact's extremes where the spikes outnumber the window's samples, at coarse
/// resolution: those are clipped, and the legend says so); padded by 8%.
fn frame_of(signals: &[&[f64]], refs: &[&[f64]]) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for r in refs.iter().flat_map(|c| c.iter()).filter(|v| v.is_finite()) {
        (lo, hi) = (lo.min(*r), hi.max(*r));
    }
    for s in signals {
        let mut v: Vec<f64> = s.iter().copied().filter(|v| v.is_finite()).collect();
        if v.is_empty() {
            continue;
        }
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        (lo, hi) = (lo.min(q(0.02)), hi.max(q(0.98)));
    }
    let pad = 0.08 * (hi - lo).max(1e-12);
    (lo - pad, hi + pad)
}

/// `v` with at most four decimals and no trailing zeros (0.01, 0.2667).
fn short(v: f64) -> String {
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A filtered signal drawn in `range`: where it leaves the frame too, its label says so.
fn filtered_series(
    label: &str,
    t: &[f64],
    v: &[f64],
    color: RGBColor,
    range: (f64, f64),
) -> Series {
    let mut s = raw_series(label, t, v, color, range);
    s.width = 2;
    s
}

/// Raw samples drawn thin behind their filtered signal; where they leave the frame `range` (the
/// impact spikes) the legend says so and gives their extremes.
fn raw_series(label: &str, t: &[f64], v: &[f64], color: RGBColor, range: (f64, f64)) -> Series {
    let (lo, hi) = v
        .iter()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let label = if lo < range.0 || hi > range.1 {
        format!("{label} (clipped at the frame; from {lo:.2} to {hi:.2})")
    } else {
        label.to_string()
    };
    Series::new(&label, t.to_vec(), v.to_vec(), color).thin()
}

/// The first time at which `v` exceeds `level` (NaN if it never does).
fn first_above(t: &[f64], v: &[f64], level: f64) -> f64 {
    t.iter()
        .zip(v)
        .find(|(_, p)| **p > level)
        .map_or(f64::NAN, |(t, _)| *t)
}

/// The mean of `v` over the samples with t in [a, b].
fn window_mean(t: &[f64], v: &[f64], a: f64, b: f64) -> f64 {
    let w: Vec<f64> = t
        .iter()
        .zip(v)
        .filter(|(t, _)| **t >= a && **t <= b)
        .map(|(_, p)| *p)
        .collect();
    w.iter().sum::<f64>() / w.len().max(1) as f64
}

/// The 3D dam break's `pressure_sensors.png` from its columns (pressure_sensors.csv: t√(g/H),
/// each sensor raw and its running median): S1 and S4 raw behind the medians, Lobovsky et al.'s
/// S1 mean, Zhou et al.'s P1 plateau and Buchner's measured P1 at S4's height.
pub fn sensors_figure(
    png: &Path,
    res: f64,
    t: &[f64],
    raw: &[Vec<f64>],
    medians: &[Vec<f64>],
) -> anyhow::Result<()> {
    let names = ["p_S1", "p_S2", "p_S3", "p_S4"];
    let (et, ep) = buchner_p1()?;
    let range = frame_of(
        &[&medians[0], &medians[1], &medians[2], &medians[3]],
        &[&ep, &[S1_PLATEAU]],
    );
    let sensor = |k: usize| format!("{} (y = {}H)", &names[k][2..], short(SENSORS[k]));
    // the raw samples of the lowest sensor and of the one at P1's height behind their medians
    let mut series = vec![
        raw_series(
            &format!("{}, raw samples", sensor(0)),
            t,
            &raw[0],
            LIGHT_BLUE,
            range,
        ),
        raw_series(
            &format!("{}, raw samples", sensor(3)),
            t,
            &raw[3],
            LIGHT_ORANGE,
            range,
        ),
    ];
    for (k, m) in medians.iter().enumerate() {
        series.push(filtered_series(
            &format!("{}, {MEDIAN_LABEL}", sensor(k)),
            t,
            m,
            COLORS[[0, 2, 3, 4][k]],
            range,
        ));
    }
    series.push(
        Series::new(
            &format!(
                "Zhou et al. (1999): P1 plateau ≈ {ZHOU_P1_PLATEAU} over [3.5, 5.5], S4's reference"
            ),
            vec![3.5, 5.5],
            vec![ZHOU_P1_PLATEAU; 2],
            BLACK,
        )
        .dashed(),
    );
    series.push(
        Series::new(
            &format!("Lobovsky et al. (2014): S1 mean ≈ {S1_PLATEAU} over t√(g/H) ∈ [3.5, 5.5]"),
            vec![3.5, 5.5],
            vec![S1_PLATEAU; 2],
            COLORS[1],
        )
        .dashed(),
    );
    series.push(Series::new(
        &format!("{BUCHNER_LABEL}, at S4's height"),
        et,
        ep,
        COLORS[5],
    ));
    line_chart_with(
        png,
        &format!(
            "3D dam break (Lobovsky et al. 2014), H/Δx = {res}: wall pressures S1–S4 against \
             Lobovsky's S1 and the 2D experiment's P1"
        ),
        "t √(g/H)",
        "p / (ρ0 g H)",
        &series,
        &ChartOptions {
            x_range: Some((t[0], t[t.len() - 1])),
            y_range: Some(range),
        },
    )?;
    Ok(())
}

fn dam_3d(
    runs: &Path,
    out: &Path,
    files: &mut Vec<PathBuf>,
    rows: &mut Vec<Row>,
    quick: bool,
) -> anyhow::Result<()> {
    let dir = runs.join("dam_break_3d");
    let s = summary(&dir)?;
    let pr = Table::read(&dir.join("probes.csv"))?;
    let t = pr.col("t")?;
    let names = ["p_S1", "p_S2", "p_S3", "p_S4"];
    let mut raw = vec![];
    for n in names {
        raw.push(pr.col(n)?);
    }
    let res = s["parameters"]["resolution"].as_f64().unwrap_or(0.0);
    let mut medians = vec![];
    let mut cols = vec![t.clone()];
    for p in &raw {
        let smooth = running_median(&t, p, MEDIAN_HALF);
        cols.push(p.clone());
        cols.push(smooth.clone());
        medians.push(smooth);
    }
    let png = out.join("pressure_sensors.png");
    sensors_figure(&png, res, &t, &raw, &medians)?;
    files.push(png);
    let csv = out.join("pressure_sensors.csv");
    write_columns(
        &csv,
        &[
            "t_sqrt_g_over_H",
            "p_S1",
            "p_S1_median",
            "p_S2",
            "p_S2_median",
            "p_S3",
            "p_S3_median",
            "p_S4",
            "p_S4_median",
        ],
        &cols,
    )?;
    files.push(csv);
    let arrival = first_above(&t, &raw[0], 0.05);
    let c = "dam_break_3d";
    rows.push(checked(
        c,
        "S1: first arrival t√(g/H) (p > 0.05ρ0gH)",
        "≈ 2.4–2.5 (2D: dam_break_wall's P1)".into(),
        format!("{arrival:.3}"),
        arrival,
        (2.3, 2.6),
    ));
    let (s1, s4) = (
        window_mean(&t, &raw[0], 3.5, 5.5),
        window_mean(&t, &raw[3], 3.5, 5.5),
    );
    rows.push(checked(
        c,
        "S1 (y = 0.01H): mean p/(ρ0gH) over t√(g/H) ∈ [3.5, 5.5] (the known excess)",
        format!("≈ {S1_PLATEAU} (Lobovsky et al. 2014)"),
        format!("{s1:.3}"),
        s1,
        (0.45, 1.0),
    ));
    rows.push(checked(
        c,
        "S4 (y = 0.2667H): mean p/(ρ0gH) over t√(g/H) ∈ [3.5, 5.5] (the known deficit)",
        format!("≈ {ZHOU_P1_PLATEAU} (Zhou et al. 1999's P1, the same height and geometry)"),
        format!("{s4:.3}"),
        s4,
        (0.3, 0.75),
    ));
    let _ = quick; // the same tolerances at both resolutions
    common_rows(c, &s, rows, false);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_measured_p1_parses_with_its_rows_and_times() {
        let (t, p) = buchner_p1().unwrap();
        assert_eq!((t.len(), p.len()), (98, 98));
        assert_eq!((t[0], t[97]), (2.02512, 7.29946));
        assert!(t.windows(2).all(|w| w[1] > w[0]), "times not increasing");
        assert!(p.iter().all(|v| (-0.05..0.9).contains(v)), "{p:?}");
        // the curve is the reference the checks' numbers come from: its arrival (the first
        // sample above 0.05ρ0gH), its first peak and its plateau mean agree with them
        let arrival = first_above(&t, &p, 0.05);
        assert!((arrival - ZHOU_P1_ARRIVAL).abs() < 0.1, "{arrival}");
        let peak = t
            .iter()
            .zip(&p)
            .filter(|(x, _)| **x <= arrival + 1.0)
            .fold(0.0f64, |m, (_, v)| m.max(*v));
        assert!((peak - ZHOU_P1_PEAK).abs() < 0.05, "{peak}");
        let plateau = window_mean(&t, &p, 3.5, 5.5);
        assert!((plateau - ZHOU_P1_PLATEAU).abs() < 0.03, "{plateau}");
    }

    #[test]
    fn raw_samples_beyond_the_frame_say_so() {
        let t = [0.0, 1.0, 2.0];
        let s = raw_series("P1, raw", &t, &[0.1, 6.09, 0.2], LIGHT_BLUE, (-0.1, 1.0));
        assert!(
            s.label.contains("clipped") && s.label.contains("6.09"),
            "{}",
            s.label
        );
        let s = raw_series("P1, raw", &t, &[0.1, 0.5, 0.2], LIGHT_BLUE, (-0.1, 1.0));
        assert_eq!(s.label, "P1, raw");
        let (lo, hi) = frame_of(&[&[0.2, 0.6]], &[&[0.7]]);
        assert!(lo < 0.0 && hi > 0.7 && hi < 0.8, "{lo} {hi}");
        // one sample in a thousand far out does not set the frame
        let mut sig = vec![0.5; 1000];
        sig[10] = -5.0;
        let (lo, _) = frame_of(&[&sig], &[&[0.7]]);
        assert!(lo > -0.1, "{lo}");
    }
}
