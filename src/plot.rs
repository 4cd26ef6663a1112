//! Figures from the CSV outputs (plotters, bitmap backend, embedded DejaVu Sans font: no system
//! fonts or C libraries needed).

use crate::energy::LEDGER;
use crate::io::read_csv;
use anyhow::{Context, bail};
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::{Path, PathBuf};
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // the font is compiled in; registration can only fail on a corrupt build
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One curve of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub dashed: bool,
    /// Draw the points as markers (no line).
    pub markers: bool,
    pub color: RGBColor,
}

impl Series {
    pub fn new(label: &str, x: Vec<f64>, y: Vec<f64>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            x,
            y,
            dashed: false,
            markers: false,
            color,
        }
    }

    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// A palette that reads well in print.
pub const COLORS: [RGBColor; 6] = [
    RGBColor(0, 90, 181),
    RGBColor(220, 50, 32),
    RGBColor(0, 140, 70),
    RGBColor(120, 60, 160),
    RGBColor(230, 140, 0),
    RGBColor(60, 60, 60),
];

/// Write the RGB `canvas` of `size` to `path` as PNG, atomically (a temporary file synced and
/// renamed over it: a full disk or a signal leaves the previous figure or none, never a
/// truncated one; the error names the file).
fn write_png(path: &Path, size: (u32, u32), canvas: &[u8]) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, size.0, size.1);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // the settings of the encoder plotters wrote with (image's PngEncoder default: fast
        // compression, adaptive filtering), so the figures keep their bytes
        enc.set_compression(png::Compression::Fast);
        enc.set_filter(png::FilterType::Sub);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut w = enc
            .write_header()
            .with_context(|| format!("cannot encode {}", path.display()))?;
        w.write_image_data(canvas)
            .with_context(|| format!("cannot encode {}", path.display()))?;
    }
    crate::io::write_atomic(path, &bytes).map_err(|e| {
        // (no partial temporary file is left behind)
        let _ = std::fs::remove_file(path.with_extension("tmp"));
        anyhow::anyhow!("cannot write {}: {e}", path.display())
    })
}

/// A line chart with labelled axes and a legend, written to `path` (PNG).
pub fn line_chart(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> anyhow::Result<()> {
    register_font();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in series {
        for (&x, &y) in s.x.iter().zip(&s.y) {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if x0 > x1 {
        bail!("nothing to plot in {}", path.display());
    }
    if x1 == x0 {
        x1 = x0 + 1.0;
    }
    let pad = if y1 > y0 {
        0.06 * (y1 - y0)
    } else {
        0.5 * y0.abs().max(1e-12)
    };
    let (y0, y1) = (y0 - pad, y1 + pad);
    // one number format for the whole axis: scientific when the range is tiny or huge
    let big = y0.abs().max(y1.abs());
    let sci = !(2e-2..1e4).contains(&big);
    let size = (1000, 640);
    // drawn in memory, written at once (write_png): never a truncated figure
    let mut canvas = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut canvas, size).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(18)
            .x_label_area_size(52)
            .y_label_area_size(100)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc(ylabel)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 19))
            .y_label_formatter(&|v| {
                // a tick at zero is zero (not -4.24e-22 from the tick arithmetic)
                let v = if v.abs() < 1e-9 * (y1 - y0) { 0.0 } else { *v };
                if v == 0.0 {
                    "0".to_string()
                } else if sci {
                    format!("{v:.2e}")
                } else {
                    format!("{v:.3}")
                }
            })
            .draw()?;
        for s in series {
            let pts: Vec<(f64, f64)> =
                s.x.iter()
                    .zip(&s.y)
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .map(|(&x, &y)| (x, y))
                    .collect();
            let style = ShapeStyle::from(&s.color).stroke_width(2);
            let color = s.color;
            if s.markers {
                chart
                    .draw_series(
                        pts.iter().map(|&(x, y)| {
                            Circle::new((x, y), 6, ShapeStyle::from(&color).filled())
                        }),
                    )?
                    .label(s.label.clone())
                    .legend(move |(x, y)| Circle::new((x + 8, y), 5, color.filled()));
            } else if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 10, 6, style))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2))
                    });
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(legend_corner(series, (x0, x1), (y0, y1)))
            .draw()?;
        root.present()?;
    }
    write_png(path, size, &canvas)
}

/// The corner of the plot where the legend covers the fewest data points (the legend box is
/// taken as 40% of the width and 35% of the height).
fn legend_corner(
    series: &[Series],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> SeriesLabelPosition {
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let (w, h) = ((x1 - x0).max(1e-300), (y1 - y0).max(1e-300));
    let mut best = (usize::MAX, SeriesLabelPosition::UpperRight);
    for (pos, right, upper) in corners {
        let n = series
            .iter()
            .flat_map(|s| s.x.iter().zip(&s.y))
            .filter(|&(&x, &y)| {
                let (u, v) = ((x - x0) / w, (y - y0) / h);
                let inx = if right { u > 0.6 } else { u < 0.4 };
                let iny = if upper { v > 0.65 } else { v < 0.35 };
                inx && iny
            })
            .count();
        if n < best.0 {
            best = (n, pos);
        }
    }
    best.1
}

/// A CSV table with named columns.
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
    path: PathBuf,
}

impl Table {
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let (header, rows) =
            read_csv(path).with_context(|| format!("cannot read {}", path.display()))?;
        Ok(Self {
            header,
            rows,
            path: path.to_path_buf(),
        })
    }

    /// The column names, in file order.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    pub fn col(&self, name: &str) -> anyhow::Result<Vec<f64>> {
        let k = self
            .header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{} has no column `{name}`", self.path.display()))?;
        // (`read` checked that every row has a value in every column)
        Ok(self
            .rows
            .iter()
            .map(|r| r.get(k).copied().unwrap_or(f64::NAN))
            .collect())
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
}

/// The figures of one run directory: energy components (normalised as the paper) and, for the
/// drop, the semi-axis against the analytic solution. Returns the files written.
pub fn plot_run(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let energy = Table::read(&dir.join("energy.csv"))?;
    if energy.is_empty() {
        bail!("{} has no rows", dir.join("energy.csv").display());
    }
    let figs = dir.join("figures");
    crate::io::rundir::record(dir, &["figures/"])
        .with_context(|| format!("cannot record {} in its run directory", figs.display()))?;
    std::fs::create_dir_all(&figs).with_context(|| format!("cannot create {}", figs.display()))?;
    let summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
    let labels = RunLabels::of(summary.as_ref());
    let mut written = energy_figures(&energy, &figs, &labels)?;
    written.extend(profile_figure(summary.as_ref(), &figs, &labels)?);
    written.extend(cavity_figures(summary.as_ref(), &figs, &labels)?);
    let probes = dir.join("probes.csv");
    if probes.exists() {
        let pr = Table::read(&probes)?;
        written.extend(impact_figure(&pr, &figs, &labels)?);
        let r = summary
            .as_ref()
            .and_then(|v| v["parameters"]["R"].as_f64())
            .unwrap_or(1.0);
        written.extend(drop_figure(&pr, &figs, &labels, r)?);
        // the other cases' probes (gravity cases, user tanks)
        if pr.col("E_m").is_err() && pr.col("a").is_err() {
            written.extend(probe_figures(&pr, &figs, &labels)?);
        }
    }
    Ok(written)
}

/// The path of the figure `name` in `figs` (a run's `figures/`), recorded in the run
/// directory's manifest before it is drawn (io/rundir.rs: `run --force` removes what deltasph
/// wrote, and only that).
fn figure(figs: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let dir = figs.parent().unwrap_or(Path::new("."));
    crate::io::rundir::claim(dir, &format!("figures/{name}"))?;
    Ok(figs.join(name))
}

/// How the figures of a run name it and its time.
struct RunLabels {
    /// 1 / the time unit (T, L/U, …), 1 without one.
    tscale: f64,
    /// `t / (T)`, or `t`.
    tlabel: String,
    /// What every title says of the run: case, resolution, scheme, N, and the time unit.
    about: String,
    /// The summary's energy scale `e_m0` (E_M0, or the case's scale where E_M0 is none).
    e_scale: Option<f64>,
}

impl RunLabels {
    /// The labels of a run from its summary.json, if any.
    fn of(summary: Option<&serde_json::Value>) -> Self {
        let unit = summary
            .and_then(|v| {
                Some((
                    v["time_unit"].as_f64()?,
                    v["time_unit_name"].as_str()?.to_string(),
                ))
            })
            .filter(|(u, _)| *u > 0.0);
        let (tscale, tlabel) = match unit {
            Some((u, name)) => (1.0 / u, format!("t / ({name})")),
            None => (1.0, "t".to_string()),
        };
        let about = summary.map_or(String::new(), |v| {
            let p = &v["parameters"];
            let scheme = match p["scheme"].as_str() {
                Some("delta") => "δ-SPH",
                Some("standard") => "standard SPH",
                Some("alpha") => "α-SPH",
                _ => "",
            };
            let integ = match p["integrator"].as_str() {
                Some("rk4") => "RK4",
                Some("symplectic") => "symplectic",
                _ => "",
            };
            let unit = match (v["time_unit_name"].as_str(), v["time_unit"].as_f64()) {
                (Some("T"), Some(u)) => format!("; T = {u:.4} (the period)"),
                (Some(n), Some(u)) => format!("; {n} = {u:.4}"),
                _ => String::new(),
            };
            format!(
                " — {}, resolution {}, {scheme} {integ}, N = {}{unit}",
                v["case"].as_str().unwrap_or(""),
                p["resolution"],
                v["particles"]
            )
        });
        Self {
            tscale,
            tlabel,
            about,
            e_scale: summary.and_then(|v| v["e_m0"].as_f64()),
        }
    }

    /// The `t` column of `table` in the time unit.
    fn times(&self, table: &Table) -> anyhow::Result<Vec<f64>> {
        Ok(table.col("t")?.iter().map(|x| x * self.tscale).collect())
    }
}

/// `energy.png` (the energy budget: E_M, E_C, the ledger's heats, E_tot, over E_M0) and
/// `energy_total.png` (E_tot alone: the time-integration error).
fn energy_figures(energy: &Table, figs: &Path, labels: &RunLabels) -> anyhow::Result<Vec<PathBuf>> {
    let (tlabel, about) = (labels.tlabel.as_str(), &labels.about);
    let t = labels.times(energy)?;
    let e_m = energy.col("E_m")?;
    let e_c = energy.col("E_c")?;
    let e_tot = energy.col("E_tot")?;
    let (e_m0, e_c0, e_tot0) = (e_m[0], e_c[0], e_tot[0]);
    // (a case whose E_M0 is no scale, a fluid at rest, gives its own: E_ref)
    let e_m_first = e_m0;
    let (e_m0, unit) = match labels.e_scale {
        Some(s) if s != e_m0 && s != 0.0 && s.is_finite() => (s, "E_ref"),
        _ => (e_m0, "E_M0"),
    };
    let norm = |v: &[f64], off: f64| v.iter().map(|x| (x - off) / e_m0).collect::<Vec<_>>();
    let over = |s: &str| s.replace("E_M0", unit);
    let mut written = Vec::new();
    let p = figure(figs, "energy.png")?;
    let mut series = vec![
        Series::new(
            if unit == "E_M0" {
                "E_M/E_M0 − 1".to_string()
            } else {
                format!("(E_M − E_M0)/{unit}")
            }
            .as_str(),
            t.clone(),
            norm(&e_m, e_m_first),
            COLORS[0],
        ),
        Series::new(
            &over("(E_C − E_C0)/E_M0"),
            t.clone(),
            norm(&e_c, e_c0),
            COLORS[1],
        ),
    ];
    // the heats of the ledger (Q_δ always: the paper's headline; the others where they are not
    // zero throughout: Q_ν with viscosity, Q_s and Q̂_s with walls)
    let heat_colors = [
        COLORS[2],
        COLORS[4],
        COLORS[3],
        RGBColor(0, 170, 200),
        RGBColor(200, 0, 120),
    ];
    for (k, entry) in LEDGER.iter().enumerate() {
        let always = entry.heat == "Q_delta";
        let q = match energy.col(entry.heat) {
            Ok(q) => q,
            Err(_) if !always => continue,
            Err(e) => return Err(e),
        };
        if always || q.iter().any(|&x| x != 0.0) {
            let color = heat_colors
                .get(k)
                .copied()
                .unwrap_or(COLORS[k % COLORS.len()]);
            let label = format!("{}/{unit}", entry.symbol);
            series.push(Series::new(&label, t.clone(), norm(&q, 0.0), color));
        }
    }
    series.push(Series::new(
        &over("(E_tot − E_tot0)/E_M0"),
        t.clone(),
        norm(&e_tot, e_tot0),
        COLORS[5],
    ));
    line_chart(
        &p,
        &format!("Energy budget{about}"),
        tlabel,
        &over("energy / E_M0"),
        &series,
    )?;
    written.push(p);
    let p = figure(figs, "energy_total.png")?;
    line_chart(
        &p,
        &format!("Total energy (time-integration error){about}"),
        tlabel,
        &over("(E_tot − E_tot0) / E_M0"),
        &[Series::new(
            &over("(E_tot − E_tot0)/E_M0"),
            t.clone(),
            norm(&e_tot, e_tot0),
            COLORS[5],
        )],
    )?;
    written.push(p);
    Ok(written)
}

/// A channel flow's `profile.png`: the last state's layer velocities against the exact series
/// (summary.json's `reference.profile`, docs/physics.md §15), if the run has one.
fn profile_figure(
    summary: Option<&serde_json::Value>,
    figs: &Path,
    labels: &RunLabels,
) -> anyhow::Result<Option<PathBuf>> {
    let Some(rows) = summary.and_then(|v| v["reference"]["profile"].as_array()) else {
        return Ok(None);
    };
    let col = |k: usize| -> Vec<f64> {
        rows.iter()
            .map(|r| r[k].as_f64().unwrap_or(f64::NAN))
            .collect()
    };
    let (y, u, e) = (col(0), col(1), col(2));
    if y.is_empty() {
        return Ok(None);
    }
    let t = summary.and_then(|v| v["reference"]["t_nu_over_h2"].as_f64());
    let p = figure(figs, "profile.png")?;
    let mut sph = Series::new("SPH (mean of each layer of Δx)", u, y.clone(), COLORS[0]);
    sph.markers = true;
    line_chart(
        &p,
        &format!(
            "Velocity profile, tν/H² = {:.3}{}",
            t.unwrap_or(f64::NAN),
            labels.about
        ),
        "u / U",
        "y / H",
        &[Series::new("exact (series)", e, y, COLORS[1]).dashed(), sph],
    )?;
    Ok(Some(p))
}

/// The cavity's `centerline_u.png` and `centerline_v.png`: the last state's u(0.5, y) and
/// v(x, 0.5) (summary.json's `reference.profile_u`, `profile_v`) against Ghia, Ghia & Shin
/// 1982's points where the run's Re is tabulated (`reference.u_centerline`, docs/physics.md §16).
fn cavity_figures(
    summary: Option<&serde_json::Value>,
    figs: &Path,
    labels: &RunLabels,
) -> anyhow::Result<Vec<PathBuf>> {
    let Some(r) = summary.map(|v| &v["reference"]) else {
        return Ok(Vec::new());
    };
    let (Some(pu), Some(pv)) = (r["profile_u"].as_array(), r["profile_v"].as_array()) else {
        return Ok(Vec::new());
    };
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let s: Vec<f64> = (0..pu.len())
        .map(|k| k as f64 / (pu.len().max(2) - 1) as f64)
        .collect();
    let (pu, pv): (Vec<f64>, Vec<f64>) =
        (pu.iter().map(num).collect(), pv.iter().map(num).collect());
    let table = |key: &str, k: usize| -> Vec<f64> {
        r[key]
            .as_array()
            .map(|a| a.iter().map(|p| num(&p[k])).collect())
            .unwrap_or_default()
    };
    let re = r["ghia_re"].as_f64();
    let mut written = Vec::new();
    for (name, key, sph, swap) in [
        ("centerline_u.png", "u_centerline", &pu, true),
        ("centerline_v.png", "v_centerline", &pv, false),
    ] {
        let (coord, ghia) = (table(key, 0), table(key, 2));
        let line = |label: &str, c: Vec<f64>, v: Vec<f64>, color| {
            if swap {
                Series::new(label, v, c, color)
            } else {
                Series::new(label, c, v, color)
            }
        };
        let mut series = vec![line(
            "SPH (Shepard average with the wall images)",
            s.clone(),
            sph.clone(),
            COLORS[0],
        )];
        if let Some(re) = re {
            let mut g = line(
                &format!("Ghia, Ghia & Shin 1982, Re = {re}"),
                coord,
                ghia,
                COLORS[1],
            );
            g.markers = true;
            series.push(g);
        }
        let p = figure(figs, name)?;
        let (title, xl, yl) = if swap {
            ("u(0.5, y)", "u / U", "y / L")
        } else {
            ("v(x, 0.5)", "x / L", "v / U")
        };
        line_chart(
            &p,
            &format!("Cavity centreline {title}{}", labels.about),
            xl,
            yl,
            &series,
        )?;
        written.push(p);
    }
    Ok(written)
}

/// The impact's `mechanical_energy.png` (E_M against the incompressible plateau), if the
/// probes have E_m and E_m_exact.
fn impact_figure(pr: &Table, figs: &Path, labels: &RunLabels) -> anyhow::Result<Option<PathBuf>> {
    let (Ok(e), Ok(ee)) = (pr.col("E_m"), pr.col("E_m_exact")) else {
        return Ok(None);
    };
    let tp = labels.times(pr)?;
    let e0 = e[0];
    let p = figure(figs, "mechanical_energy.png")?;
    line_chart(
        &p,
        &format!("Mechanical energy{}", labels.about),
        &labels.tlabel,
        "E_M / E_M0",
        &[
            Series::new(
                "SPH",
                tp.clone(),
                e.iter().map(|x| x / e0).collect(),
                COLORS[0],
            ),
            Series::new(
                "incompressible (pressure impulse)",
                tp,
                ee.iter().map(|x| x / e0).collect(),
                BLACK,
            )
            .dashed(),
        ],
    )?;
    Ok(Some(p))
}

/// The drop's `semi_axis.png` (a(t), in 3D also c(t), over R = `r`, against the analytic
/// solution), if the probes have a and a_exact.
fn drop_figure(
    pr: &Table,
    figs: &Path,
    labels: &RunLabels,
    r: f64,
) -> anyhow::Result<Option<PathBuf>> {
    let (Ok(a), Ok(ae)) = (pr.col("a"), pr.col("a_exact")) else {
        return Ok(None);
    };
    let tp = labels.times(pr)?;
    let by_r = |v: Vec<f64>| v.into_iter().map(|x| x / r).collect::<Vec<_>>();
    let p = figure(figs, "semi_axis.png")?;
    // 3D: the stretched axis c (z) beside a (x; b = a by symmetry)
    let (title, series) = match (pr.col("c"), pr.col("c_exact")) {
        (Ok(c), Ok(ce)) => (
            "Semi-axes a(t) (x) and c(t) (z)",
            vec![
                Series::new("a, SPH (second moment)", tp.clone(), by_r(a), COLORS[0]),
                Series::new("a, analytic", tp.clone(), by_r(ae), BLACK).dashed(),
                Series::new("c, SPH (second moment)", tp.clone(), by_r(c), COLORS[1]),
                Series::new("c, analytic", tp, by_r(ce), COLORS[5]).dashed(),
            ],
        ),
        _ => (
            "Semi-axis a(t)",
            vec![
                Series::new("SPH (second moment)", tp.clone(), by_r(a), COLORS[0]),
                Series::new("analytic", tp, by_r(ae), BLACK).dashed(),
            ],
        ),
    };
    line_chart(
        &p,
        &format!("{title}{}", labels.about),
        &labels.tlabel,
        "semi-axis / R",
        &series,
    )?;
    Ok(Some(p))
}

/// The other cases' probes (gravity cases, user tanks): the pressures (p_*) in
/// `pressure_probes.png`, the other columns (gauges, fronts, speeds) in `probes.png`.
fn probe_figures(pr: &Table, figs: &Path, labels: &RunLabels) -> anyhow::Result<Vec<PathBuf>> {
    let tp = labels.times(pr)?;
    let names: Vec<String> = pr.header().iter().skip(1).cloned().collect();
    let mut written = Vec::new();
    for (pressure, file, ylabel) in [
        (true, "pressure_probes.png", "p"),
        (false, "probes.png", "value"),
    ] {
        let series: Vec<Series> = names
            .iter()
            .filter(|n| n.starts_with("p_") == pressure)
            // a gauge that stayed dry has nothing to draw
            .filter(|n| pr.col(n).is_ok_and(|v| v.iter().any(|x| x.is_finite())))
            .enumerate()
            .map(|(k, n)| {
                let v = pr.col(n).expect("a column of the header");
                Series::new(n, tp.clone(), v, COLORS[k % COLORS.len()])
            })
            .collect();
        if series.is_empty() {
            continue;
        }
        let p = figure(figs, file)?;
        line_chart(
            &p,
            &format!("Probes{}", labels.about),
            &labels.tlabel,
            ylabel,
            &series,
        )?;
        written.push(p);
    }
    Ok(written)
}

/// One panel of a particle plot: positions and the analytic free surface (ellipse a, b).
pub struct ParticlePanel {
    pub title: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub ellipse: (f64, f64),
}

/// Panels of particle positions side by side, equal axis scales, the analytic ellipse dashed.
pub fn particle_panels(path: &Path, title: &str, panels: &[ParticlePanel]) -> anyhow::Result<()> {
    register_font();
    let ext = panels
        .iter()
        .flat_map(|p| p.x.iter().chain(p.y.iter()).map(|v| v.abs()))
        .chain(panels.iter().map(|p| p.ellipse.0.max(p.ellipse.1)))
        .fold(0.0f64, f64::max)
        * 1.08;
    let n = panels.len().max(1) as u32;
    let side = 620u32;
    let size = (side * n, side + 40);
    // drawn in memory, written at once (write_png): never a truncated figure
    let mut canvas = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut canvas, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 24))?;
        let areas = root.split_evenly((1, n as usize));
        for (area, p) in areas.iter().zip(panels) {
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(-ext..ext, -ext..ext)?;
            chart
                .configure_mesh()
                .x_desc("x / R")
                .y_desc("y / R")
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .disable_mesh()
                .draw()?;
            let dot = ShapeStyle::from(&COLORS[0]).filled();
            chart.draw_series(
                p.x.iter()
                    .zip(&p.y)
                    .map(|(&x, &y)| Circle::new((x, y), 1, dot)),
            )?;
            let (a, b) = p.ellipse;
            let pts: Vec<(f64, f64)> = (0..=400)
                .map(|k| {
                    let th = k as f64 / 400.0 * std::f64::consts::TAU;
                    (a * th.cos(), b * th.sin())
                })
                .collect();
            chart
                .draw_series(DashedLineSeries::new(
                    pts,
                    8,
                    5,
                    ShapeStyle::from(&COLORS[1]).stroke_width(2),
                ))?
                .label("analytic free surface")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], COLORS[1].stroke_width(2))
                });
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 14))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()?;
        }
        root.present()?;
    }
    write_png(path, size, &canvas)
}

/// A diverging blue–grey–red colour for v ∈ [−1, 1] (clamped); zero is a mid grey so that
/// particles at p = 0 stay visible on the white background.
fn diverging(v: f64) -> RGBColor {
    let v = v.clamp(-1.0, 1.0);
    let lerp = |a: f64, b: f64, t: f64| (a + (b - a) * t).round() as u8;
    let g = 165.0;
    if v < 0.0 {
        let t = -v;
        RGBColor(lerp(g, 20.0, t), lerp(g, 60.0, t), lerp(g, 200.0, t))
    } else {
        RGBColor(lerp(g, 200.0, v), lerp(g, 15.0, v), lerp(g, 15.0, v))
    }
}

/// One panel of a field plot: positions and a scalar per particle.
pub struct FieldPanel {
    pub title: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub value: Vec<f64>,
}

/// Panels (in a grid of `cols` columns) of particles coloured by a scalar in [−vmax, vmax],
/// with a shared colour bar, equal axis scales.
pub fn field_panels(
    path: &Path,
    title: &str,
    panels: &[FieldPanel],
    cols: usize,
    vmax: f64,
    bar_label: &str,
) -> anyhow::Result<()> {
    register_font();
    let rows = panels.len().div_ceil(cols.max(1));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in panels {
        for (&x, &y) in p.x.iter().zip(&p.y) {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        bail!("nothing to plot in {}", path.display());
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0);
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    let pw = 560u32;
    let ph = ((pw as f64 - 60.0) * (y1 - y0) / (x1 - x0) + 80.0).clamp(200.0, 900.0) as u32;
    let bar_w = 170u32;
    let size = (pw * cols as u32 + bar_w, ph * rows as u32 + 50);
    // drawn in memory, written at once (write_png): never a truncated figure
    let mut canvas = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut canvas, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 24))?;
        let (grid, bar) = root.split_horizontally(pw * cols as u32);
        let areas = grid.split_evenly((rows, cols));
        for (area, p) in areas.iter().zip(panels) {
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 17))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(46)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("x / L")
                .y_desc("y / L")
                .label_style(("sans-serif", 13))
                .draw()?;
            chart.draw_series(p.x.iter().zip(&p.y).zip(&p.value).map(|((&x, &y), &v)| {
                Circle::new((x, y), 2, ShapeStyle::from(&diverging(v / vmax)).filled())
            }))?;
        }
        // the colour bar
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(60)
            .margin_left(10)
            .margin_right(10)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..1.0, -vmax..vmax)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(bar_label)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()?;
        let n = 200;
        cb.draw_series((0..n).map(|k| {
            let a = -vmax + 2.0 * vmax * k as f64 / n as f64;
            let b = -vmax + 2.0 * vmax * (k + 1) as f64 / n as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                diverging(0.5 * (a + b) / vmax).filled(),
            )
        }))?;
        root.present()?;
    }
    write_png(path, size, &canvas)
}

#[cfg(test)]
mod legend_tests {
    use super::*;

    #[test]
    fn the_legend_avoids_the_data() {
        // data rising to the upper right: the legend goes elsewhere
        let x: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| v * v).collect();
        let s = [Series::new("rising", x, y, COLORS[0])];
        let pos = legend_corner(&s, (0.0, 99.0), (0.0, 9801.0));
        assert!(!matches!(pos, SeriesLabelPosition::UpperRight));
    }
}
