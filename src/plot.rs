//! Figures from the CSV outputs (plotters, bitmap backend, embedded DejaVu Sans font: no system
//! fonts or C libraries needed).

use crate::energy::LEDGER;
use crate::io::read_csv;
use anyhow::{Context, bail};
use plotters::prelude::*;
use plotters::style::FontStyle;
use plotters::style::text_anchor::{HPos, Pos, VPos};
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
    /// The line's width in pixels (2; 1 for a raw signal behind its filtered one; markers of
    /// width 1 are small).
    pub width: u32,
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
            width: 2,
        }
    }

    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    /// Drawn as markers at the points.
    pub fn markers(mut self) -> Self {
        self.markers = true;
        self
    }

    /// A one-pixel line (small markers).
    pub fn thin(mut self) -> Self {
        self.width = 1;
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

/// The ranges of a line chart where the caller chooses them (None: the data's extent, the y
/// range padded by 6%). Values outside are clipped at the frame, never drawn across the title or
/// the axis labels.
#[derive(Clone, Copy, Debug, Default)]
pub struct ChartOptions {
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
}

/// The frame of a chart's plot area in pixels (x0, y0, x1, y1), inclusive.
pub type PixelRect = (i32, i32, i32, i32);

/// A line chart with labelled axes and a legend, written to `path` (PNG).
pub fn line_chart(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> anyhow::Result<()> {
    line_chart_with(
        path,
        title,
        xlabel,
        ylabel,
        series,
        &ChartOptions::default(),
    )
}

/// [`line_chart`] with the ranges of `opts`.
pub fn line_chart_with(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    opts: &ChartOptions,
) -> anyhow::Result<()> {
    let (canvas, size, _) = render_line_chart(title, xlabel, ylabel, series, opts)
        .with_context(|| format!("cannot draw {}", path.display()))?;
    write_png(path, size, &canvas)
}

/// The width of every line chart (pixels); its height grows with the title's lines and the
/// legend's rows, the plot area keeps its size.
const CHART_WIDTH: u32 = 1000;
const TITLE_FONT: u32 = 22;
const LEGEND_FONT: u32 = 16;
const LEGEND_ROW: u32 = 24;
/// The legend's sample of a line, in pixels.
const LEGEND_SAMPLE: u32 = 30;
/// The most ticks of an axis.
const X_TICKS: usize = 10;
const Y_TICKS: usize = 9;

/// The data's extent: the finite (x, y) of every series.
fn extent(series: &[Series]) -> Option<((f64, f64), (f64, f64))> {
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
    (x0 <= x1).then_some(((x0, x1), (y0, y1)))
}

/// A line chart drawn in memory: the RGB canvas, its size, and the plot area's frame.
pub fn render_line_chart(
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    opts: &ChartOptions,
) -> anyhow::Result<(Vec<u8>, (u32, u32), PixelRect)> {
    register_font();
    let Some(((dx0, dx1), (dy0, dy1))) = extent(series) else {
        bail!("nothing to plot");
    };
    let (mut x0, mut x1) = opts.x_range.unwrap_or((dx0, dx1));
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let (y0, y1) = match opts.y_range {
        Some((a, b)) if b > a => (a, b),
        _ => {
            let pad = if dy1 > dy0 {
                0.06 * (dy1 - dy0)
            } else {
                0.5 * dy0.abs().max(1e-12)
            };
            (dy0 - pad, dy1 + pad)
        }
    };
    if !(x0.is_finite() && x1.is_finite()) {
        (x0, x1) = (dx0, dx0 + 1.0);
    }
    let (xt, xstep) = ticks(x0, x1, X_TICKS);
    let (yt, ystep) = ticks(y0, y1, Y_TICKS);
    let xlab = tick_labels(&xt, xstep);
    let ylab = tick_labels(&yt, ystep);
    // the title on as many lines as it needs, the legend below the plot area (never over the
    // data), as many rows as its entries need
    let measure = |text: &str, size: u32| -> u32 { text_width(text, size) };
    let title_lines = wrap(title, CHART_WIDTH - 40, |t| measure(t, TITLE_FONT));
    let title_h = 14 + title_lines.len() as u32 * (TITLE_FONT + 8);
    let entry_w: Vec<u32> = series
        .iter()
        .map(|s| LEGEND_SAMPLE + 8 + measure(&s.label, LEGEND_FONT) + 24)
        .collect();
    let ylab_w = ylab
        .iter()
        .map(|l| measure(l, 16))
        .max()
        .unwrap_or(0)
        .max(30);
    let y_area = ylab_w + 46;
    let legend_left = 18 + y_area;
    let (cols, rows) = legend_grid(&entry_w, CHART_WIDTH - legend_left - 18, series.len());
    let legend_h = if series.is_empty() {
        0
    } else {
        rows * LEGEND_ROW + 16
    };
    let chart_h = 580u32;
    let size = (CHART_WIDTH, title_h + chart_h + legend_h);
    // drawn in memory, written at once (write_png): never a truncated figure
    let mut canvas = vec![0u8; size.0 as usize * size.1 as usize * 3];
    let frame;
    {
        let root = BitMapBackend::with_buffer(&mut canvas, size).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, rest) = root.split_vertically(title_h);
        let (plot_area, legend_area) = rest.split_vertically(chart_h);
        let tstyle = TextStyle::from(("sans-serif", TITLE_FONT).into_font())
            .pos(Pos::new(HPos::Center, VPos::Top));
        for (k, line) in title_lines.iter().enumerate() {
            draw_marked_text(
                &top,
                line,
                &tstyle,
                TITLE_FONT,
                (
                    CHART_WIDTH as i32 / 2,
                    10 + k as i32 * (TITLE_FONT as i32 + 8),
                ),
            )?;
        }
        let mut chart = ChartBuilder::on(&plot_area)
            .margin_left(18)
            .margin_right(28)
            .margin_top(8)
            .margin_bottom(4)
            .x_label_area_size(56)
            .y_label_area_size(y_area)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let xfmt = |v: &f64| label_of(*v, &xt, &xlab);
        let yfmt = |v: &f64| label_of(*v, &yt, &ylab);
        chart
            .configure_mesh()
            .x_desc(plain_text(xlabel))
            .y_desc(plain_text(ylabel))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 19))
            .x_labels(X_TICKS)
            .y_labels(Y_TICKS)
            .x_label_formatter(&xfmt)
            .y_label_formatter(&yfmt)
            .draw()?;
        let (px, py) = chart.plotting_area().get_pixel_range();
        frame = (px.start, py.start, px.end - 1, py.end - 1);
        let bounds = ((x0, x1), (y0, y1));
        for s in series {
            let color = s.color;
            if s.markers {
                let r = if s.width <= 1 { 3 } else { 6 };
                chart.draw_series(
                    s.x.iter()
                        .zip(&s.y)
                        .filter(|&(&x, &y)| inside((x, y), bounds))
                        .map(|(&x, &y)| Circle::new((x, y), r, color.filled())),
                )?;
                continue;
            }
            let style = ShapeStyle::from(&color).stroke_width(s.width.max(1));
            for piece in clip_polyline(&s.x, &s.y, bounds) {
                if s.dashed {
                    chart.draw_series(DashedLineSeries::new(piece, 10, 6, style))?;
                } else {
                    // one path per segment: a wide polyline's miter joins at a spike's sharp
                    // turn reach far beyond the point (out of the frame); separate segments
                    // have no joins
                    chart.draw_series(
                        piece
                            .windows(2)
                            .map(|w| PathElement::new(w.to_vec(), style)),
                    )?;
                }
            }
        }
        // the legend, below the plot area
        let lstyle = TextStyle::from(("sans-serif", LEGEND_FONT).into_font())
            .pos(Pos::new(HPos::Left, VPos::Center));
        let col_w = entry_w.iter().copied().max().unwrap_or(0);
        for (k, s) in series.iter().enumerate() {
            let (c, r) = (k as u32 % cols, k as u32 / cols);
            let x = (legend_left + c * col_w) as i32;
            let y = (10 + r * LEGEND_ROW + LEGEND_ROW / 2) as i32;
            let color = s.color;
            let w = LEGEND_SAMPLE as i32;
            if s.markers {
                legend_area.draw(&Circle::new((x + w / 2, y), 5, color.filled()))?;
            } else if s.dashed {
                let st = ShapeStyle::from(&color).stroke_width(2);
                legend_area.draw(&PathElement::new(vec![(x, y), (x + 11, y)], st))?;
                legend_area.draw(&PathElement::new(vec![(x + 19, y), (x + w, y)], st))?;
            } else {
                let st = ShapeStyle::from(&color).stroke_width(s.width.clamp(1, 3));
                legend_area.draw(&PathElement::new(vec![(x, y), (x + w, y)], st))?;
            }
            draw_marked_text(&legend_area, &s.label, &lstyle, LEGEND_FONT, (x + w + 8, y))?;
        }
        root.present()?;
    }
    Ok((canvas, size, frame))
}

/// Whether (x, y) lies in the ranges (inclusive).
fn inside((x, y): (f64, f64), ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64))) -> bool {
    x >= x0 && x <= x1 && y >= y0 && y <= y1
}

/// The polyline (x, y) cut to the box: the runs of it inside, each crossing of the frame
/// replaced by the point on the frame (Liang–Barsky), a non-finite value ending a run.
pub fn clip_polyline(
    x: &[f64],
    y: &[f64],
    ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64)),
) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let pts: Vec<(f64, f64)> = x.iter().copied().zip(y.iter().copied()).collect();
    let lone = |p: (f64, f64)| p.0.is_finite() && p.1.is_finite();
    for (k, &(ax, ay)) in pts.iter().enumerate() {
        let next = pts.get(k + 1).copied();
        if !lone((ax, ay)) {
            if cur.len() > 1 {
                out.push(std::mem::take(&mut cur));
            }
            cur.clear();
            continue;
        }
        // a point with no finite neighbour: drawn alone if inside
        let Some((bx, by)) = next.filter(|&p| lone(p)) else {
            if cur.is_empty() && inside((ax, ay), ((x0, x1), (y0, y1))) {
                cur.push((ax, ay));
            }
            continue;
        };
        // the part of the segment a–b inside the box: a + t (b − a), t ∈ [t0, t1]
        let (dx, dy) = (bx - ax, by - ay);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut keep = true;
        for (p, q) in [(-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)] {
            if p == 0.0 {
                if q < 0.0 {
                    keep = false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !keep || t0 > t1 {
            if cur.len() > 1 {
                out.push(std::mem::take(&mut cur));
            }
            cur.clear();
            continue;
        }
        let a = (ax + t0 * dx, ay + t0 * dy);
        let b = (ax + t1 * dx, ay + t1 * dy);
        if cur.is_empty() || t0 > 0.0 {
            if cur.len() > 1 {
                out.push(std::mem::take(&mut cur));
            }
            cur = vec![a];
        }
        cur.push(b);
        if t1 < 1.0 {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    // (a single point, a lone sample inside, is kept as a run of one)
    out
}

/// Tick positions in [lo, hi], at most `max` of them: plotters' own key points for the axis
/// (the multiples of 1, 2 or 5 × 10^k it labels), and their step.
pub fn ticks(lo: f64, hi: f64, max: usize) -> (Vec<f64>, f64) {
    use plotters::coord::ranged1d::Ranged;
    use plotters::coord::types::RangedCoordf64;
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return (vec![lo], 1.0);
    }
    let t = RangedCoordf64::from(lo..hi).key_points(max);
    let step = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    let step = if step.is_finite() && step > 0.0 {
        step
    } else {
        hi - lo
    };
    (t, step)
}

/// The labels of ticks `step` apart: one format for the axis, with enough decimals (or, for
/// tiny or huge values, mantissa digits) that adjacent labels differ; a tick at zero is "0".
pub fn tick_labels(ticks: &[f64], step: f64) -> Vec<String> {
    let big = ticks.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let zero = |v: f64| v.abs() < 1e-9 * step;
    // decimals that resolve the step (2.5e-4 → 4: 1.00025 − 1.0002 shows as 1.0003 − 1.0002)
    let decimals = (-(step.log10()) - 1e-6).ceil().max(0.0) as usize;
    let sci = big >= 1e5 || (big < 1e-2 && big > 0.0) || decimals > 5;
    ticks
        .iter()
        .map(|&v| {
            if zero(v) {
                "0".to_string()
            } else if sci {
                // one exponent for the axis, the largest value's; mantissa digits to the
                // step's place (−0.2e-7 … −1.4e-7)
                let e = big.log10().floor() as i32;
                let digits = (e as f64 - (step.log10() + 1e-6).floor()).max(0.0) as usize;
                let m = v / 10f64.powi(e);
                format!("{m:.digits$}e{e}")
            } else {
                format!("{v:.decimals$}")
            }
        })
        .collect()
}

/// The label of the tick at `v` (plotters asks with the key points given).
fn label_of(v: f64, ticks: &[f64], labels: &[String]) -> String {
    ticks
        .iter()
        .zip(labels)
        .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
        .map_or_else(String::new, |(_, l)| l.clone())
}

/// The label of a tick plotters asks for on an axis of [lo, hi] with at most `n` ticks: the
/// format of [`tick_labels`] (for the panels drawn with plotters' own mesh).
fn axis_formatter(lo: f64, hi: f64, n: usize) -> impl Fn(&f64) -> String {
    let (t, step) = ticks(lo, hi, n);
    let l = tick_labels(&t, step);
    move |v| label_of(*v, &t, &l)
}

/// The legend's grid: columns of the widest entry that fit in `avail` pixels (at least one),
/// and the rows they need for `n` entries.
pub fn legend_grid(widths: &[u32], avail: u32, n: usize) -> (u32, u32) {
    let w = widths.iter().copied().max().unwrap_or(1).max(1);
    let cols = (avail / w).clamp(1, n.max(1) as u32);
    (cols, (n as u32).div_ceil(cols))
}

/// `text` split at spaces into lines of at most `max` pixels as `width` measures them (a word
/// longer than a line stays whole); the split prefers " — " and "; " where one fits.
pub fn wrap(text: &str, max: u32, width: impl Fn(&str) -> u32) -> Vec<String> {
    if width(text) <= max {
        return vec![text.to_string()];
    }
    for sep in [" — ", "; ", ": "] {
        if let Some(k) = text.find(sep) {
            let (a, b) = (
                &text[..k + sep.trim_end().len()],
                text[k + sep.len()..].trim(),
            );
            if width(a) <= max && width(b) <= max {
                return vec![a.trim().to_string(), b.to_string()];
            }
        }
    }
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        let cand = if cur.is_empty() {
            word.to_string()
        } else {
            format!("{cur} {word}")
        };
        if width(&cand) > max && !cur.is_empty() {
            lines.push(std::mem::take(&mut cur));
            cur = word.to_string();
        } else {
            cur = cand;
        }
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

/// The combining circumflex (Q̂_s): the font's glyph for it has an advance of its own, so a
/// label drawn as one string shows "Q^_s"; [`draw_marked_text`] draws it over its letter.
const COMBINING_HAT: char = '\u{302}';

/// The width in pixels of `text` at `size` in the chart font (a combining mark takes none).
fn text_width(text: &str, size: u32) -> u32 {
    let plain: String = text.chars().filter(|c| *c != COMBINING_HAT).collect();
    let font = ("sans-serif", size).into_font();
    match font.box_size(&plain) {
        Ok((w, _)) => w,
        Err(_) => (plain.chars().count() as u32) * size * 6 / 10,
    }
}

/// `text` for a label plotters draws itself (an axis title): a letter with a combining
/// circumflex written "Q̂" becomes "Q-hat" there (never a stray "^").
pub fn plain_text(text: &str) -> String {
    text.replace(COMBINING_HAT, "-hat")
}

/// Draw `text` with `style` at `pos`, a combining circumflex centred over the letter before it.
/// The style's horizontal anchor is honoured for the whole text (left, centre); vertically
/// as given.
fn draw_marked_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    style: &TextStyle,
    size: u32,
    pos: (i32, i32),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    if !text.contains(COMBINING_HAT) {
        area.draw_text(text, style, pos)?;
        return Ok(());
    }
    // draw from the left: the whole text's width decides where it starts
    let total = text_width(text, size) as i32;
    let x0 = match style.pos.h_pos {
        HPos::Center => pos.0 - total / 2,
        HPos::Right => pos.0 - total,
        HPos::Left => pos.0,
    };
    let left = style.pos(Pos::new(HPos::Left, style.pos.v_pos));
    let plain: String = text.chars().filter(|c| *c != COMBINING_HAT).collect();
    area.draw_text(&plain, &left, (x0, pos.1))?;
    // each mark over the letter before it, raised to clear a capital
    let chars: Vec<char> = text.chars().collect();
    let mut before = String::new();
    for (k, &c) in chars.iter().enumerate() {
        if c == COMBINING_HAT {
            continue;
        }
        if chars.get(k + 1) == Some(&COMBINING_HAT) {
            let (a, w) = (
                text_width(&before, size) as i32,
                text_width(&c.to_string(), size) as i32,
            );
            let hat = "\u{2c6}";
            let hw = text_width(hat, size) as i32;
            let lift = (size as i32 * 3) / 10;
            area.draw_text(hat, &left, (x0 + a + (w - hw) / 2, pos.1 - lift))?;
        }
        before.push(c);
    }
    Ok(())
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
    for (pressure, file) in [(true, "pressure_probes.png"), (false, "probes.png")] {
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
        let shown: Vec<&str> = series.iter().map(|s| s.label.as_str()).collect();
        let ylabel = if pressure {
            "p (the run's units)".to_string()
        } else {
            probe_axis_label(&shown)
        };
        let p = figure(figs, file)?;
        line_chart(
            &p,
            &format!("Probes{}", labels.about),
            &labels.tlabel,
            &ylabel,
            &series,
        )?;
        written.push(p);
    }
    Ok(written)
}

/// What a probe column measures, from its name (the cases' probe headers): a length, a speed,
/// an energy, a power, a ratio; None where the name does not say.
fn probe_quantity(name: &str) -> Option<&'static str> {
    let n = name.to_ascii_lowercase();
    if n.contains("_over_") || n.contains("rel_err") || n.contains("ratio") || n == "exact" {
        Some("ratio")
    } else if n.starts_with("eta")
        || n.starts_with("front")
        || n.starts_with("surface")
        || n.contains("height")
        || n.starts_with("y_")
        || n.starts_with("x_")
    {
        Some("length")
    } else if n.contains("speed") || n.starts_with("u_") || n.starts_with("v_") || n.contains("vel")
    {
        Some("speed")
    } else if n.starts_with("e_") {
        Some("energy")
    } else if n.contains("power") {
        Some("power")
    } else {
        None
    }
}

/// The y label of a figure of probe columns that may measure different things: the columns
/// with what each measures, in the run's units (never a bare "value"); when that is longer
/// than the axis, the kinds alone.
fn probe_axis_label(names: &[&str]) -> String {
    let kinds: Vec<Option<&str>> = names.iter().map(|n| probe_quantity(n)).collect();
    let same = kinds.windows(2).all(|w| w[0] == w[1]);
    let full = match (same, kinds.first().copied().flatten()) {
        (true, Some(k)) => format!("{} ({k}, the run's units)", names.join(", ")),
        _ => {
            let parts: Vec<String> = names
                .iter()
                .zip(&kinds)
                .map(|(n, k)| match k {
                    Some(k) => format!("{n} ({k})"),
                    None => n.to_string(),
                })
                .collect();
            format!("{}; the run's units", parts.join(", "))
        }
    };
    if full.chars().count() <= 60 {
        return full;
    }
    let mut ks: Vec<&str> = kinds.iter().map(|k| k.unwrap_or("other")).collect();
    ks.dedup();
    format!("the legend's probes: {} (the run's units)", ks.join(", "))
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
        let fmt = axis_formatter(-ext, ext, X_TICKS);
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
                .x_labels(X_TICKS)
                .y_labels(X_TICKS)
                .x_label_formatter(&fmt)
                .y_label_formatter(&fmt)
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
        let (xf, yf) = (
            axis_formatter(x0, x1, X_TICKS),
            axis_formatter(y0, y1, X_TICKS),
        );
        let bf = axis_formatter(-vmax, vmax, X_TICKS);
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
                .x_labels(X_TICKS)
                .y_labels(X_TICKS)
                .x_label_formatter(&xf)
                .y_label_formatter(&yf)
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
            .y_labels(X_TICKS)
            .y_label_formatter(&bf)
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
mod chart_tests {
    use super::*;

    #[test]
    fn tick_labels_of_a_narrow_range_differ() {
        // (the old format, three decimals, wrote 1.004 under every tick of these)
        for (lo, hi) in [
            (1.0040, 1.0049),
            (1.00449, 1.00467),
            (0.0, 1e-7),
            (-2.5e-9, 3e-9),
            (1e5, 1e5 + 3.0),
            (-0.99956, -0.99933),
            (0.0, 12.0),
            (-3.0, 2.1),
            (1e-4, 3e-4),
        ] {
            let (t, step) = ticks(lo, hi, 9);
            assert!(t.len() >= 2, "{lo}..{hi}: {t:?}");
            let tol = 1e-9 * step;
            assert!(
                t.iter().all(|v| *v >= lo - tol && *v <= hi + tol),
                "{lo}..{hi}: {t:?}"
            );
            let l = tick_labels(&t, step);
            for w in l.windows(2) {
                assert_ne!(w[0], w[1], "{lo}..{hi}: {l:?}");
            }
            // and each label reads back as its tick, to within a tenth of the step
            for (v, s) in t.iter().zip(&l) {
                let back: f64 = s.parse().unwrap();
                assert!((back - v).abs() < 0.1 * step, "{lo}..{hi}: {s} for {v}");
            }
        }
        let (t, step) = ticks(1.0040, 1.0049, 9);
        assert_eq!(tick_labels(&t, step)[..2], ["1.0040", "1.0041"]);
        let (t, step) = ticks(-3.0, 2.1, 9);
        assert!(tick_labels(&t, step).contains(&"0".to_string()));
        // a tiny range: one exponent for the axis (not −2e-8 beside −1.0e-7)
        let (t, step) = ticks(-1.45e-7, 0.1e-7, 9);
        let l = tick_labels(&t, step);
        assert!(l.iter().all(|s| s == "0" || s.ends_with("e-7")), "{l:?}");
    }

    #[test]
    fn a_value_outside_the_range_is_clipped_at_the_frame() {
        let bounds = ((0.0, 10.0), (-1.0, 1.0));
        // a spike to −2.7 between two samples inside
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [0.0, 0.5, -2.7, 0.5];
        let runs = clip_polyline(&x, &y, bounds);
        assert_eq!(runs.len(), 2, "{runs:?}");
        for r in &runs {
            for &(a, b) in r {
                assert!(
                    (0.0..=10.0).contains(&a) && (-1.0..=1.0).contains(&b),
                    "{runs:?}"
                );
            }
        }
        // the first run leaves at y = −1 on the segment (1, 0.5)–(2, −2.7), the second enters
        // on (2, −2.7)–(3, 0.5)
        let leave = *runs[0].last().unwrap();
        let enter = runs[1][0];
        assert!((leave.1 + 1.0).abs() < 1e-12 && (leave.0 - (1.0 + 1.5 / 3.2)).abs() < 1e-12);
        assert!((enter.1 + 1.0).abs() < 1e-12 && (enter.0 - (2.0 + 1.7 / 3.2)).abs() < 1e-12);
        // inside the box, nothing changes; a NaN ends a run
        let runs = clip_polyline(
            &[0.0, 1.0, 2.0, 3.0, 4.0],
            &[0.0, 0.1, f64::NAN, 0.2, 0.3],
            bounds,
        );
        assert_eq!(
            runs,
            vec![vec![(0.0, 0.0), (1.0, 0.1)], vec![(3.0, 0.2), (4.0, 0.3)]]
        );
    }

    /// Whether the pixel (x, y) of an RGB canvas `w` wide has the colour `c`.
    fn pixel_is(canvas: &[u8], w: u32, (x, y): (i32, i32), c: RGBColor) -> bool {
        let k = 3 * (y as usize * w as usize + x as usize);
        canvas[k..k + 3] == [c.0, c.1, c.2]
    }

    #[test]
    fn a_spike_stays_inside_the_plot_area() {
        // the impact's one-sample spikes (samples 0.6 px apart, ±2.7): a wide polyline's
        // miter joins drew them across the title and the axis labels; and a range chosen below
        // the spike clips it at the frame
        let x: Vec<f64> = (0..1400).map(|k| k as f64 * 0.0057).collect();
        let y: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(k, _)| match k % 97 {
                0 => -2.7,
                1 => 1.9,
                2 => -1.6,
                _ => 0.4,
            })
            .collect();
        let color = RGBColor(1, 2, 250);
        let s = [Series::new("spiky", x, y, color)];
        for opts in [
            ChartOptions::default(),
            ChartOptions {
                y_range: Some((-0.5, 1.0)),
                ..ChartOptions::default()
            },
        ] {
            let (canvas, (w, h), (fx0, fy0, fx1, fy1)) =
                render_line_chart("spikes", "t", "p", &s, &opts).unwrap();
            let mut drawn = 0;
            for py in 0..h as i32 {
                for px in 0..w as i32 {
                    if !pixel_is(&canvas, w, (px, py), color) {
                        continue;
                    }
                    // the legend's sample is the one place outside the frame it may be
                    let in_frame = px >= fx0 - 1 && px <= fx1 + 1 && py >= fy0 - 1 && py <= fy1 + 1;
                    let in_legend = py > fy1 + 56;
                    assert!(
                        in_frame || in_legend,
                        "({px}, {py}) outside {:?}",
                        (fx0, fy0, fx1, fy1)
                    );
                    drawn += in_frame as usize;
                }
            }
            assert!(drawn > 1000, "{drawn}");
        }
    }

    #[test]
    fn the_legend_is_below_the_data_and_its_entries_fit() {
        let (cols, rows) = legend_grid(&[200, 300, 250], 800, 3);
        assert_eq!((cols, rows), (2, 2));
        assert_eq!(legend_grid(&[900], 800, 1), (1, 1));
        assert_eq!(legend_grid(&[100; 7], 800, 7), (7, 1));
        // a chart with data in every corner: the legend takes rows of its own below the frame
        let x: Vec<f64> = (0..=100).map(|k| k as f64).collect();
        let up: Vec<f64> = x.iter().map(|v| (v / 10.0).sin()).collect();
        let down: Vec<f64> = up.iter().map(|v| -v).collect();
        let a = RGBColor(3, 200, 4);
        let s = [
            Series::new("a long label for the first curve", x.clone(), up, a),
            Series::new("the second curve", x, down, COLORS[1]),
        ];
        let (canvas, (w, h), (_, _, _, fy1)) =
            render_line_chart("t", "x", "y", &s, &ChartOptions::default()).unwrap();
        let sample = (fy1 + 57..h as i32)
            .flat_map(|py| (0..w as i32).map(move |px| (px, py)))
            .filter(|&p| pixel_is(&canvas, w, p, a))
            .count();
        assert!(sample >= 30, "no legend sample below the frame: {sample}");
    }

    #[test]
    fn long_titles_wrap_and_the_hat_is_drawn_over_its_letter() {
        let width = |t: &str| text_width(t, TITLE_FONT);
        let t = "Energy budget — oscillating_drop, resolution 50, δ-SPH RK4, N = 7845; T = 1.2345 (the period) and more words to make it long";
        let lines = wrap(t, 900, width);
        assert!(
            lines.len() >= 2 && lines.iter().all(|l| width(l) <= 900),
            "{lines:?}"
        );
        assert_eq!(lines.join(" "), t);
        // Q̂_s takes the width of Q_s: the mark has no advance of its own
        assert_eq!(
            text_width("Q\u{302}_s/E_M0", 16),
            text_width("Q_s/E_M0", 16)
        );
        assert_eq!(plain_text("Q\u{302}_s"), "Q-hat_s");
    }
}

#[cfg(test)]
mod probe_label_tests {
    use super::*;

    #[test]
    fn a_probe_axis_names_its_quantities_not_value() {
        let l = probe_axis_label(&["front_x", "column_height_now"]);
        assert_eq!(l, "front_x, column_height_now (length, the run's units)");
        let l = probe_axis_label(&["surface_y", "max_speed"]);
        assert_eq!(l, "surface_y (length), max_speed (speed); the run's units");
        let many = [
            "eta_x2",
            "eta_x3",
            "eta_x4",
            "piston_power",
            "a_long_column_name",
        ];
        let l = probe_axis_label(&many);
        assert!(
            l.chars().count() <= 70 && l.contains("length") && l.contains("power"),
            "{l}"
        );
        assert!(!l.contains("value"));
    }
}
