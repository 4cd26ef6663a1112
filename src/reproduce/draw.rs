//! Drawing a study's figures from its runs' CSV files: the line charts of the figure table
//! (`plan.rs`), the particles of Fig. 1, the pressure fields of Fig. 11, the aspect-ratio points.

use super::plan::*;
use crate::cases::patch_impact::energy_loss_ratio;
use crate::plot::{
    COLORS, FieldPanel, ParticlePanel, Series, Table, field_panels, line_chart, particle_panels,
};
use anyhow::Context;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// (t / time unit, value) of a quantity of a run.
pub(super) fn series(dir: &Path, q: Quantity) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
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

/// Draw one figure: PNG + long-format CSV (series, t_over_T, value) + rows of the report.
pub(super) fn draw(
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
pub(super) fn draw_particles(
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

pub(super) fn summary_json(dir: &Path) -> anyhow::Result<serde_json::Value> {
    let p = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    Ok(serde_json::from_str(&text)?)
}

/// Fig. 11: pressure snapshots, δ-SPH in the upper half and standard SPH in the lower half.
pub(super) fn draw_pressure(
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
pub(super) fn draw_aspect(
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
