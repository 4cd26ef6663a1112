//! Pictures of particle snapshots: a run's ParaView files (`particles.pvd`, `particles/*.vtu`,
//! written with the key `snapshot_every`) read back and drawn as dots coloured by a field, with a
//! colour bar and equal axis scales (plotters, the embedded DejaVu Sans font, as in `plot.rs`).
//! `cargo run --release --example snapshot -- DIR` draws one; docs/gallery.md shows one per case.
//!
//! The reader knows the files deltasph writes (`io/vtk.rs`: raw appended little-endian arrays
//! with a `UInt64` byte count before each, their offsets in the XML header), not every VTK file.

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

/// A particle snapshot read back: positions (z = 0 in 2D), the simulation time if the file
/// holds it, and every point array by name.
#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    /// The `TIME` field data.
    pub time: Option<f64>,
    /// The particle positions.
    pub points: Vec<[f64; 3]>,
    /// (name, components, values interleaved per point) of every point array.
    pub arrays: Vec<(String, usize, Vec<f64>)>,
}

impl Snapshot {
    /// The point array `name` (its components per point and its values), if the file has it.
    pub fn array(&self, name: &str) -> Option<(usize, &[f64])> {
        self.arrays
            .iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, c, v)| (*c, v.as_slice()))
    }

    /// 3 when any particle has a z ≠ 0, else 2.
    pub fn dimension(&self) -> usize {
        if self.points.iter().any(|p| p[2] != 0.0) {
            3
        } else {
            2
        }
    }

    /// The particle spacing Δx = (m/ρ)^(1/d) of the first particle (the lattice's, as every
    /// case sets m = ρΔx^d), if the file has mass and density.
    pub fn spacing(&self) -> Option<f64> {
        let (_, m) = self.array("mass")?;
        let (_, rho) = self.array("density")?;
        let v = m.first()? / rho.first()?;
        let dx = if self.dimension() == 3 {
            v.cbrt()
        } else {
            v.sqrt()
        };
        (dx.is_finite() && dx > 0.0).then_some(dx)
    }
}

/// The value of attribute `key` in an XML start tag `tag` (no entity decoding: deltasph's
/// names need none).
fn attr<'a>(tag: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!(" {key}=\"");
    let start = tag.find(&pat)? + pat.len();
    let len = tag[start..].find('"')?;
    Some(&tag[start..start + len])
}

/// Read a `.vtu` written by deltasph (`io/vtk.rs`), or a `.pvtu` index and its pieces (a
/// distributed run's snapshot).
pub fn read_vtu(path: &Path) -> anyhow::Result<Snapshot> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    if path.extension().is_some_and(|e| e == "pvtu") {
        return read_pvtu(path, &bytes);
    }
    let marker = b"<AppendedData encoding=\"raw\">";
    let Some(at) = bytes.windows(marker.len()).position(|w| w == marker) else {
        bail!(
            "{}: not a deltasph snapshot (no raw appended data)",
            path.display()
        );
    };
    let Some(under) = bytes[at..].iter().position(|&b| b == b'_') else {
        bail!("{}: the appended data has no `_` marker", path.display());
    };
    let data = &bytes[at + under + 1..];
    let head = std::str::from_utf8(&bytes[..at])
        .with_context(|| format!("{}: the XML header is not UTF-8", path.display()))?;
    let mut snap = Snapshot::default();
    let mut in_point_data = false;
    for line in head.lines().map(str::trim) {
        if line.starts_with("<PointData") {
            in_point_data = true;
        } else if line.starts_with("</PointData") {
            in_point_data = false;
        }
        if !line.starts_with("<DataArray") {
            continue;
        }
        let (Some(name), Some(ty), Some(offset)) =
            (attr(line, "Name"), attr(line, "type"), attr(line, "offset"))
        else {
            bail!(
                "{}: a DataArray without Name, type or offset",
                path.display()
            );
        };
        let offset: usize = offset
            .parse()
            .with_context(|| format!("{}: offset of {name}", path.display()))?;
        let width = match ty {
            "Float64" | "Int64" => 8,
            _ => continue, // the cells' types (UInt8): not needed
        };
        let count = data
            .get(offset..offset + 8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize)
            .with_context(|| format!("{}: {name} lies past the end", path.display()))?;
        let raw = data
            .get(offset + 8..offset + 8 + count)
            .with_context(|| format!("{}: {name} is truncated", path.display()))?;
        let values: Vec<f64> = raw
            .chunks_exact(width)
            .map(|b| {
                let b: [u8; 8] = b.try_into().expect("8 bytes");
                if ty == "Int64" {
                    i64::from_le_bytes(b) as f64
                } else {
                    f64::from_le_bytes(b)
                }
            })
            .collect();
        let components: usize = attr(line, "NumberOfComponents")
            .map_or(Ok(1), str::parse)
            .with_context(|| format!("{}: components of {name}", path.display()))?;
        match name {
            "TIME" => snap.time = values.first().copied(),
            "Points" => snap.points = values.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect(),
            _ if in_point_data => snap.arrays.push((name.to_string(), components, values)),
            _ => {}
        }
    }
    let n = snap.points.len();
    for (name, c, v) in &snap.arrays {
        if v.len() != c * n {
            bail!(
                "{}: {name} has {} values for {n} points",
                path.display(),
                v.len()
            );
        }
    }
    Ok(snap)
}

/// A `.pvtu` index (`text`) and its pieces, concatenated.
fn read_pvtu(path: &Path, text: &[u8]) -> anyhow::Result<Snapshot> {
    let text = String::from_utf8_lossy(text);
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut all = Snapshot::default();
    for line in text.lines().map(str::trim) {
        let Some(source) = line
            .starts_with("<Piece")
            .then(|| attr(line, "Source"))
            .flatten()
        else {
            continue;
        };
        let piece = read_vtu(&dir.join(source))?;
        all.time = all.time.or(piece.time);
        all.points.extend(piece.points);
        if all.arrays.is_empty() {
            all.arrays = piece.arrays;
        } else {
            for ((_, _, v), (_, _, w)) in all.arrays.iter_mut().zip(piece.arrays) {
                v.extend(w);
            }
        }
    }
    if all.points.is_empty() && all.arrays.is_empty() {
        bail!("{}: names no pieces", path.display());
    }
    Ok(all)
}

/// The snapshots of a run directory's `particles.pvd`: (time, file), in time order.
pub fn read_pvd(path: &Path) -> anyhow::Result<Vec<(f64, PathBuf)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for line in text.lines().map(str::trim) {
        if !line.starts_with("<DataSet") {
            continue;
        }
        let (Some(t), Some(f)) = (attr(line, "timestep"), attr(line, "file")) else {
            bail!("{}: a DataSet without timestep or file", path.display());
        };
        let t: f64 = t
            .parse()
            .with_context(|| format!("{}: timestep {t}", path.display()))?;
        out.push((t, dir.join(f)));
    }
    Ok(out)
}

/// What colours the particles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// The pressure p = c0²(ρ − ρ0) (+ the case's background pressure).
    Pressure,
    /// The speed |u|.
    Speed,
    /// The density ρ.
    Density,
}

impl Field {
    /// `pressure`, `speed` or `density`.
    pub fn parse(s: &str) -> anyhow::Result<Self> {
        match s {
            "pressure" | "p" => Ok(Field::Pressure),
            "speed" | "velocity" | "u" => Ok(Field::Speed),
            "density" | "rho" => Ok(Field::Density),
            _ => bail!("field `{s}`: allowed pressure, speed, density"),
        }
    }

    /// The name in a title.
    pub fn label(self) -> &'static str {
        match self {
            Field::Pressure => "pressure p",
            Field::Speed => "speed |u|",
            Field::Density => "density ρ",
        }
    }

    /// One value per particle.
    pub fn values(self, s: &Snapshot) -> anyhow::Result<Vec<f64>> {
        let name = match self {
            Field::Pressure => "pressure",
            Field::Speed => "velocity",
            Field::Density => "density",
        };
        let (c, v) = s
            .array(name)
            .with_context(|| format!("the snapshot has no `{name}` array"))?;
        Ok(if self == Field::Speed {
            v.chunks_exact(c)
                .map(|u| u.iter().map(|x| x * x).sum::<f64>().sqrt())
                .collect()
        } else {
            v.to_vec()
        })
    }
}

/// A perceptually ordered colour map (viridis, from its published end and mid points) at
/// t ∈ [0, 1] (clamped).
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (71.0, 44.0, 122.0),
        (59.0, 81.0, 139.0),
        (44.0, 113.0, 142.0),
        (33.0, 144.0, 141.0),
        (39.0, 173.0, 129.0),
        (92.0, 200.0, 99.0),
        (170.0, 220.0, 50.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour levels of a picture: a few dozen read as well as a continuous map, and the PNG of
/// thousands of dots stays small (a continuous map makes every dot a new colour).
const LEVELS: usize = 24;

/// `t` ∈ [0, 1] moved to the middle of its level (of [`LEVELS`]).
fn level(t: f64) -> f64 {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let k = ((t * LEVELS as f64) as usize).min(LEVELS - 1);
    (k as f64 + 0.5) / LEVELS as f64
}

/// The colour bar's range: the 0.5 and 99.5 percentiles of the finite values (one spike, as at
/// the instant of an impact, does not wash out the rest), widened where they coincide.
pub fn colour_range(values: &[f64]) -> (f64, f64) {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(0.005), at(0.995));
    if hi > lo {
        (lo, hi)
    } else {
        let pad = if lo == 0.0 { 1.0 } else { 0.5 * lo.abs() };
        (lo - pad, hi + pad)
    }
}

/// Draw `snap` to `path` (PNG): its particles as dots of about their spacing coloured by
/// `field` in 24 levels, equal axis scales (a 3D snapshot is seen from +z, nearer particles
/// drawn last), a labelled colour bar and `title` above.
pub fn draw_snapshot(
    path: &Path,
    snap: &Snapshot,
    field: Field,
    title: &str,
) -> anyhow::Result<()> {
    register_font();
    let values = field.values(snap)?;
    if snap.points.is_empty() {
        bail!("no particles to draw in {}", path.display());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &snap.points {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let dx = snap.spacing().unwrap_or(0.0);
    let pad = dx.max(0.03 * (x1 - x0).max(y1 - y0)).max(1e-12);
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    // the plotting area: its longer side 640 px, the other in the data's ratio (not below 180)
    let aspect = (y1 - y0) / (x1 - x0);
    let (pw, ph) = if aspect <= 1.0 {
        (640.0, (640.0 * aspect).max(180.0))
    } else {
        ((640.0 / aspect).max(180.0), 640.0)
    };
    let (left, bottom, top, margin, bar_w) = (70.0, 50.0, 44.0, 12.0, 130.0);
    let width = (pw + left + 2.0 * margin + bar_w) as u32;
    let height = (ph + bottom + top + 2.0 * margin) as u32;
    // the ranges widened so that one unit is as many pixels along x as along y
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
    let (hx, hy) = (0.5 * scale * pw, 0.5 * scale * ph);
    let (lo, hi) = colour_range(&values);

    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let (plot, bar) = root.split_horizontally(width - bar_w as u32);
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 20))
        .margin(margin as u32)
        .x_label_area_size(bottom as u32)
        .y_label_area_size(left as u32)
        .build_cartesian_2d(cx - hx..cx + hx, cy - hy..cy + hy)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x")
        .y_desc("y")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    // the dots: the particle spacing in pixels (at least one pixel)
    let (px_w, _) = chart.plotting_area().dim_in_pixel();
    let radius = (0.5 * dx / (2.0 * hx) * px_w as f64)
        .clamp(1.0, 12.0)
        .round() as i32;
    let mut order: Vec<usize> = (0..snap.points.len()).collect();
    order.sort_by(|&a, &b| snap.points[a][2].total_cmp(&snap.points[b][2]));
    chart.draw_series(order.into_iter().map(|i| {
        let p = snap.points[i];
        let colour = viridis(level((values[i] - lo) / (hi - lo)));
        Circle::new((p[0], p[1]), radius, colour.filled())
    }))?;
    // the colour bar, its labels on its right (the bar fills 0.7 of its width: a gap before them)
    let decimals = (2.0 - (hi - lo).log10().floor()).clamp(0.0, 8.0) as usize;
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(top as u32 + margin as u32)
        .margin_bottom(bottom as u32 + margin as u32)
        .margin_left(6)
        .margin_right(4)
        .right_y_label_area_size(bar_w as u32 - 34)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(field.label())
        .y_label_formatter(&|v| format!("{v:.decimals$}"))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()?;
    let n = 200;
    cb.draw_series((0..n).map(|k| {
        let a = lo + (hi - lo) * k as f64 / n as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (0.7, b)],
            viridis((k as f64 + 0.5) / n as f64).filled(),
        )
    }))?;
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// The snapshot to draw from `input`: a `.vtu` or `.pvtu` file, a `.pvd` (its last snapshot)
/// or a run directory (its `particles.pvd`'s last snapshot).
pub fn last_snapshot(input: &Path) -> anyhow::Result<PathBuf> {
    let pvd = if input.is_dir() {
        input.join("particles.pvd")
    } else if input.extension().is_some_and(|e| e == "pvd") {
        input.to_path_buf()
    } else {
        return Ok(input.to_path_buf());
    };
    if !pvd.exists() {
        bail!(
            "{} has no particles.pvd: run with --set snapshot_every=…",
            input.display()
        );
    }
    read_pvd(&pvd)?
        .pop()
        .map(|(_, f)| f)
        .with_context(|| format!("{} lists no snapshot", pvd.display()))
}

/// The title of a picture: the case (from the run directory's summary.json, if any), the field
/// and the time (also in the case's time unit when the summary gives it).
pub fn title_for(run_dir: Option<&Path>, snap: &Snapshot, field: Field) -> String {
    let summary: Option<serde_json::Value> = run_dir
        .and_then(|d| std::fs::read_to_string(d.join("summary.json")).ok())
        .and_then(|s| serde_json::from_str(&s).ok());
    let case = summary
        .as_ref()
        .and_then(|s| s["case"].as_str().map(str::to_string))
        .unwrap_or_else(|| "snapshot".into());
    let time = match (snap.time, summary.as_ref()) {
        (Some(t), Some(s)) => match (s["time_unit"].as_f64(), s["time_unit_name"].as_str()) {
            (Some(u), Some(name)) if u > 0.0 && u != 1.0 => {
                format!(" at t = {t:.3} ({:.2} {name})", t / u)
            }
            _ => format!(" at t = {t:.3}"),
        },
        (Some(t), None) => format!(" at t = {t:.3}"),
        (None, _) => String::new(),
    };
    let view = if snap.dimension() == 3 {
        ", seen from +z"
    } else {
        ""
    };
    format!("{case}: {}{time}{view}", field.label())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::vtk::{PointField, VtuExtras, write_vtu_with};

    #[test]
    fn a_written_snapshot_reads_back_and_draws() {
        let dir = tempfile::tempdir().unwrap();
        let n = 50;
        let points: Vec<[f64; 3]> = (0..n)
            .map(|i| [(i % 10) as f64 * 0.1, (i / 10) as f64 * 0.1, 0.0])
            .collect();
        let vel: Vec<f64> = (0..n).flat_map(|i| [i as f64, 0.0, 0.0]).collect();
        let rho = vec![1.0; n];
        let p: Vec<f64> = (0..n).map(|i| -(i as f64)).collect();
        let m = vec![0.01; n];
        let ids: Vec<u32> = (0..n as u32).collect();
        let path = dir.path().join("s.vtu");
        write_vtu_with(
            &path,
            &points,
            &[
                PointField {
                    name: "velocity",
                    components: 3,
                    values: &vel,
                },
                PointField {
                    name: "density",
                    components: 1,
                    values: &rho,
                },
                PointField {
                    name: "pressure",
                    components: 1,
                    values: &p,
                },
                PointField {
                    name: "mass",
                    components: 1,
                    values: &m,
                },
            ],
            &VtuExtras {
                time: Some(0.25),
                ids: Some(&ids),
            },
        )
        .unwrap();
        let s = read_vtu(&path).unwrap();
        assert_eq!(s.time, Some(0.25));
        assert_eq!(s.points, points);
        assert_eq!(s.array("pressure").unwrap().1, &p[..]);
        assert_eq!(s.array("id").unwrap().1[7], 7.0);
        assert_eq!(Field::Speed.values(&s).unwrap()[3], 3.0);
        assert!((s.spacing().unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(s.dimension(), 2);
        let png = dir.path().join("s.png");
        draw_snapshot(&png, &s, Field::Pressure, "test").unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 1000);
        // a truncated file is refused, not read as zeros
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 200]).unwrap();
        assert!(read_vtu(&path).is_err());
    }

    #[test]
    fn the_colour_range_ignores_one_spike() {
        let mut v: Vec<f64> = (0..1000).map(|i| i as f64 / 1000.0).collect();
        v.push(1e6);
        let (lo, hi) = colour_range(&v);
        assert!(lo < 0.01 && hi < 1.0, "{lo} {hi}");
        assert_eq!(colour_range(&[2.0, 2.0]), (1.0, 3.0));
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
    }
}
