//! Plots as SVG and PNG that render the same on any machine: text is drawn with DejaVu Sans,
//! embedded in the binary (assets/, free licence), never looked up in the system's fonts.
//!
//! One description type per kind of figure ([`LinePlot`], [`ScatterPlot`], [`BarPlot`], [`Trajectory3d`]);
//! `write` draws it twice, `<stem>.svg` and `<stem>.png`.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::error::{Error, Result};

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Font family name the plots use (registered from the embedded DejaVu Sans).
pub const FAMILY: &str = "sans-serif";

fn ensure_font() {
    REGISTER.call_once(|| {
        // The embedded font is a fixed, valid TTF: failure here is a build defect, not input.
        let _ok = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok();
        let _ok = plotters::style::register_font(FAMILY, FontStyle::Bold, FONT).is_ok();
    });
}

/// `<stem>.<ext>`: the extension appended to the whole stem, never replacing a part of it after
/// a dot (`s1-light-b0.01_phase_plane` → `s1-light-b0.01_phase_plane.svg`).
pub fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Figure size in pixels (PNG) and user units (SVG).
pub const SIZE: (u32, u32) = (1000, 620);
/// Margin around every chart, px.
const MARGIN_PX: u32 = 16;
/// Height of the x-axis label area, px.
const X_LABEL_AREA_PX: u32 = 48;
/// Width of the y-axis label area, px.
const Y_LABEL_AREA_PX: u32 = 84;
/// Height of the caption (title) band, px, as plotters lays out a title of up to 24 px.
const CAPTION_PX: u32 = 40;
/// The plotting area of a line plot inside [`SIZE`], px.
const PLOT_PX: (f64, f64) = (
    (SIZE.0 - 2 * MARGIN_PX - Y_LABEL_AREA_PX) as f64,
    (SIZE.1 - 2 * MARGIN_PX - X_LABEL_AREA_PX - CAPTION_PX) as f64,
);
/// A line series of at most this many points also gets a dot at each point.
const FEW_POINTS: usize = 40;

/// Font size of marker labels, px.
const MARKER_FONT_PX: f64 = 13.0;
/// Height of one row of marker labels, px.
const MARKER_ROW_PX: f64 = 17.0;

/// The series palette (colour-blind-safe Okabe–Ito).
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// One line of a [`LinePlot`].
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points (x, y) in axis units.
    pub points: Vec<(f64, f64)>,
}

/// A vertical marker line with a label (e.g. a mesh harmonic).
#[derive(Debug, Clone)]
pub struct Marker {
    /// Position on the x axis.
    pub x: f64,
    /// Label drawn beside the line.
    pub label: String,
}

/// An x–y line plot.
#[derive(Debug, Clone, Default)]
pub struct LinePlot {
    /// Title (the case: speed, torque, backlash).
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Vertical markers.
    pub markers: Vec<Marker>,
    /// Logarithmic y axis (values ≤ 0 are dropped).
    pub log_y: bool,
    /// Logarithmic x axis.
    pub log_x: bool,
}

/// A scatter plot of points (Poincaré sections, bifurcation diagrams).
#[derive(Debug, Clone, Default)]
pub struct ScatterPlot {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Point groups, each with a legend name.
    pub groups: Vec<Series>,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Point radius, px.
    pub radius: u32,
}

/// One group of bars of a [`BarPlot`] (one value per category).
#[derive(Debug, Clone)]
pub struct BarGroup {
    /// Legend text.
    pub name: String,
    /// One value per category, in y-axis units (non-finite values are not drawn).
    pub values: Vec<f64>,
}

/// A grouped bar chart (e.g. wavelet-packet band energies per channel).
#[derive(Debug, Clone, Default)]
pub struct BarPlot {
    /// Title.
    pub title: String,
    /// x-axis label (what the categories are, with units).
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Category labels, left to right.
    pub categories: Vec<String>,
    /// Bar groups, drawn side by side within each category.
    pub groups: Vec<BarGroup>,
}

/// A 3-D line (x, ẋ, t), as the paper's "3-D trajectory" figures.
#[derive(Debug, Clone, Default)]
pub struct Trajectory3d {
    /// Title.
    pub title: String,
    /// Axis labels (x, y, z) with units.
    pub labels: [String; 3],
    /// Points.
    pub points: Vec<(f64, f64, f64)>,
}

pub(super) fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Plot {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

pub(super) fn finite_range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() && (!log || v > 0.0) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        return if log { (0.1, 1.0) } else { (0.0, 1.0) };
    }
    if hi <= lo {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    if log {
        (lo / 1.5, hi * 1.5)
    } else {
        let pad = 0.04 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

fn write_both(
    stem: &Path,
    draw: &dyn Fn(DrawingArea<SVGBackend, Shift>) -> Result<()>,
    draw_png: &dyn Fn(DrawingArea<BitMapBackend, Shift>) -> Result<()>,
) -> Result<Vec<PathBuf>> {
    write_both_sized(stem, SIZE, draw, draw_png)
}

/// Draws a figure of `size` px as `<stem>.svg` and `<stem>.png` (the font registered, the
/// folder made).
pub(super) fn write_both_sized(
    stem: &Path,
    size: (u32, u32),
    draw: &dyn Fn(DrawingArea<SVGBackend, Shift>) -> Result<()>,
    draw_png: &dyn Fn(DrawingArea<BitMapBackend, Shift>) -> Result<()>,
) -> Result<Vec<PathBuf>> {
    ensure_font();
    if let Some(dir) = stem.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
    }
    let svg = with_ext(stem, "svg");
    let png = with_ext(stem, "png");
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(root)?;
    }
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw_png(root)?;
    }
    Ok(vec![svg, png])
}

/// Short numeric labels: 3 significant digits, engineering-friendly.
pub(super) fn fmt_tick(v: f64) -> String {
    // Axes are in µm, m/s, Hz, …: anything this small is round-off of a zero tick.
    if v.abs() < 1e-12 {
        return "0".into();
    }
    let a = v.abs();
    let trim = |t: String| {
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    };
    if !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else if a >= 1000.0 {
        format!("{v:.0}")
    } else {
        // Four significant digits: close ticks (1.965, 1.970 s) stay distinct, log ticks stay short.
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        trim(format!("{v:.decimals$}"))
    }
}

/// A tick label of an axis spanning `span` (its units): as [`fmt_tick`], with as many more
/// decimals as neighbouring ticks (about a tenth of the span apart) need to differ, so that a
/// narrow axis far from zero reads `218.6012, 218.6014` instead of `218.6, 218.6`.
pub(super) fn fmt_tick_in(v: f64, span: f64) -> String {
    let a = v.abs();
    if a < 1e-12 || !(span.is_finite() && span > 0.0) || !(1e-3..1e5).contains(&a) {
        return fmt_tick(v);
    }
    let step = span / 10.0;
    // Decimals for the step's first significant digit, and one more for the 2 and 5 steps.
    let need = (1 - step.log10().floor() as i32).clamp(0, 9) as usize;
    let have = if a >= 1000.0 {
        0
    } else {
        (3 - a.log10().floor() as i32).max(0) as usize
    };
    if need <= have {
        return fmt_tick(v);
    }
    let t = format!("{v:.need$}");
    t.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Title font size that fits the figure width (DejaVu Sans averages ~0.55 em per character).
pub(super) fn title_size(title: &str) -> u32 {
    let chars = title.chars().count().max(1) as f64;
    let fit = (f64::from(SIZE.0) - 40.0) / (0.55 * chars);
    fit.clamp(12.0, 24.0) as u32
}

fn tx(v: f64, log: bool) -> f64 {
    if log { v.log10() } else { v }
}

/// A tick label on an axis of (transformed) span `span`.
fn tick(v: f64, log: bool, span: f64) -> String {
    if log {
        fmt_tick(10f64.powf(v))
    } else {
        fmt_tick_in(v, span)
    }
}

fn draw_line<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    p: &LinePlot,
    path: &Path,
) -> Result<()> {
    let ((x0, x1), (y0, y1)) = p.ranges();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&p.title, (FAMILY, title_size(&p.title)))
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_AREA_PX)
        .y_label_area_size(Y_LABEL_AREA_PX)
        .build_cartesian_2d(
            tx(x0, p.log_x)..tx(x1, p.log_x),
            tx(y0, p.log_y)..tx(y1, p.log_y),
        )
        .map_err(|e| plot_err(path, e))?;
    let (lx, ly) = (p.log_x, p.log_y);
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .x_label_formatter(&|v| tick(*v, lx, tx(x1, lx) - tx(x0, lx)))
        .y_label_formatter(&|v| tick(*v, ly, tx(y1, ly) - tx(y0, ly)))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| plot_err(path, e))?;
    let (ty0, ty1) = (tx(y0, ly), tx(y1, ly));
    // Marker labels are laid out in rows by their width (`marker_rows`), so that close markers
    // (shaft orders near 0 Hz, alarms on neighbouring recordings) never overlap; `ranges` left
    // the head-room the rows need.
    let (tx0, tx1) = (tx(x0, lx), tx(x1, lx));
    let row_step = MARKER_ROW_PX / PLOT_PX.1 * (ty1 - ty0);
    for (m, (start, row)) in p.markers.iter().zip(p.marker_rows((tx0, tx1))) {
        let x = tx(m.x, lx);
        let grey = RGBColor(150, 150, 150);
        chart
            .draw_series(LineSeries::new(
                vec![(x, ty0), (x, ty1)],
                grey.stroke_width(1),
            ))
            .map_err(|e| plot_err(path, e))?;
        chart
            .draw_series(std::iter::once(Text::new(
                m.label.clone(),
                (start, ty1 - row as f64 * row_step),
                (FAMILY, MARKER_FONT_PX as u32)
                    .into_font()
                    .color(&RGBColor(80, 80, 80)),
            )))
            .map_err(|e| plot_err(path, e))?;
    }
    // A `limit <name>` series is drawn dashed in the colour of the series `<name>`, the colour
    // of the channel it limits; the other series take the palette in order.
    let mut plain = 0usize;
    let colours: Vec<(RGBColor, bool)> = p
        .series
        .iter()
        .map(|s| {
            let of = s.name.strip_prefix("limit ").and_then(|n| {
                p.series
                    .iter()
                    .filter(|t| !t.name.starts_with("limit "))
                    .position(|t| t.name == n)
            });
            match of {
                Some(k) => (PALETTE[k % PALETTE.len()], true),
                None => {
                    plain += 1;
                    (PALETTE[(plain - 1) % PALETTE.len()], false)
                }
            }
        })
        .collect();
    for (s, &(color, limit)) in p.series.iter().zip(&colours) {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|(x, y)| {
                x.is_finite() && y.is_finite() && (!ly || *y > 0.0) && (!lx || *x > 0.0)
            })
            .map(|&(x, y)| (tx(x, lx), tx(y, ly)))
            .collect();
        // Wide strokes are rasterized as polygons (slow for dense curves): dense lines stay 1 px.
        let width = if pts.len() > 1500 { 1 } else { 2 };
        // A series of few points (a trend over a handful of blocks, one block's single value)
        // gets a dot at each: a lone point is no line, and the dots show where the values are.
        if pts.len() <= FEW_POINTS && !limit {
            chart
                .draw_series(pts.iter().map(|&q| Circle::new(q, 3, color.filled())))
                .map_err(|e| plot_err(path, e))?;
        }
        let series = if limit {
            chart
                .draw_series(DashedLineSeries::new(pts, 8, 5, color.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
        } else {
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(width)))
                .map_err(|e| plot_err(path, e))?
        };
        if !s.name.is_empty() {
            series.label(s.name.clone()).legend(move |(x, y)| {
                let w = if limit { 1 } else { 3 };
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(w))
            });
        }
    }
    if p.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .label_font((FAMILY, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(p.legend_corner(((tx0, tx1), (ty0, ty1))))
            .draw()
            .map_err(|e| plot_err(path, e))?;
    }
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

fn draw_scatter<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    p: &ScatterPlot,
    path: &Path,
) -> Result<()> {
    let lx = p.log_x;
    let xr = finite_range(
        p.groups.iter().flat_map(|g| g.points.iter().map(|q| q.0)),
        lx,
    );
    let yr = finite_range(
        p.groups.iter().flat_map(|g| g.points.iter().map(|q| q.1)),
        false,
    );
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&p.title, (FAMILY, title_size(&p.title)))
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_AREA_PX)
        .y_label_area_size(96)
        .build_cartesian_2d(tx(xr.0, lx)..tx(xr.1, lx), yr.0..yr.1)
        .map_err(|e| plot_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .x_label_formatter(&|v| tick(*v, lx, tx(xr.1, lx) - tx(xr.0, lx)))
        .y_label_formatter(&|v| fmt_tick_in(*v, yr.1 - yr.0))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| plot_err(path, e))?;
    let r = p.radius.max(1);
    for (i, g) in p.groups.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = g
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!lx || *x > 0.0))
            .map(|&(x, y)| (tx(x, lx), y))
            .collect();
        let series = chart
            .draw_series(pts.into_iter().map(|q| Circle::new(q, r, color.filled())))
            .map_err(|e| plot_err(path, e))?;
        if !g.name.is_empty() {
            series
                .label(g.name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
        }
    }
    if p.groups.iter().any(|g| !g.name.is_empty()) {
        chart
            .configure_series_labels()
            .label_font((FAMILY, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| plot_err(path, e))?;
    }
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

fn draw_3d<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    p: &Trajectory3d,
    path: &Path,
) -> Result<()> {
    let xr = finite_range(p.points.iter().map(|q| q.0), false);
    let yr = finite_range(p.points.iter().map(|q| q.1), false);
    let zr = finite_range(p.points.iter().map(|q| q.2), false);
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    // Axes are normalized to [0, 1] so the projection shows all three spans equally; tick labels
    // map back to physical units.
    let nx = |v: f64| (v - xr.0) / (xr.1 - xr.0);
    let ny = |v: f64| (v - yr.0) / (yr.1 - yr.0);
    let nz = |v: f64| (v - zr.0) / (zr.1 - zr.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(&p.title, (FAMILY, title_size(&p.title)))
        .margin(20)
        .build_cartesian_3d(0.0..1.0, 0.0..1.0, 0.0..1.0)
        .map_err(|e| plot_err(path, e))?;
    chart.with_projection(|mut pb| {
        pb.yaw = 0.6;
        pb.pitch = 0.35;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    let (xa, ya, za) = (xr, yr, zr);
    chart
        .configure_axes()
        .label_style((FAMILY, 13))
        // The x axis ends where the z axis begins: its last label would print over z's first.
        .x_formatter(&|v| {
            if *v > 0.999 {
                String::new()
            } else {
                fmt_tick_in(xa.0 + v * (xa.1 - xa.0), xa.1 - xa.0)
            }
        })
        .y_formatter(&|v| fmt_tick_in(ya.0 + v * (ya.1 - ya.0), ya.1 - ya.0))
        .z_formatter(&|v| fmt_tick_in(za.0 + v * (za.1 - za.0), za.1 - za.0))
        .light_grid_style(RGBColor(230, 230, 230))
        .max_light_lines(3)
        .draw()
        .map_err(|e| plot_err(path, e))?;
    let pts: Vec<(f64, f64, f64)> = p
        .points
        .iter()
        .filter(|q| q.0.is_finite() && q.1.is_finite() && q.2.is_finite())
        .map(|q| (nx(q.0), ny(q.1), nz(q.2)))
        .collect();
    chart
        .draw_series(LineSeries::new(pts, PALETTE[0].stroke_width(1)))
        .map_err(|e| plot_err(path, e))?;
    // Axis names as a legend line under the title (plotters' 3-D axes carry no descriptions).
    let style = (FAMILY, 16).into_font().color(&RGBColor(40, 40, 40));
    root.draw(&Text::new(
        format!(
            "axes: x = {}, y = {}, z = {}",
            p.labels[0], p.labels[1], p.labels[2]
        ),
        (20, SIZE.1 as i32 - 28),
        style,
    ))
    .map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

fn draw_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    p: &BarPlot,
    path: &Path,
) -> Result<()> {
    let n = p.categories.len().max(1);
    let (_, y1) = finite_range(
        p.groups
            .iter()
            .flat_map(|g| g.values.iter().copied())
            .chain(std::iter::once(0.0)),
        false,
    );
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&p.title, (FAMILY, title_size(&p.title)))
        .margin(MARGIN_PX)
        .x_label_area_size(56)
        .y_label_area_size(Y_LABEL_AREA_PX)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..y1.max(1e-300))
        .map_err(|e| plot_err(path, e))?;
    let cats = p.categories.clone();
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 17))
        .x_labels(n)
        .x_label_formatter(&|v| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 {
                cats.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|v| fmt_tick(*v))
        .disable_x_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| plot_err(path, e))?;
    let g = p.groups.len().max(1) as f64;
    let width = 0.8 / g;
    for (gi, grp) in p.groups.iter().enumerate() {
        let color = PALETTE[gi % PALETTE.len()];
        let bars: Vec<Rectangle<(f64, f64)>> = grp
            .values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(i, &v)| {
                let x0 = i as f64 - 0.4 + gi as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width * 0.95, v)], color.filled())
            })
            .collect();
        let series = chart.draw_series(bars).map_err(|e| plot_err(path, e))?;
        if !grp.name.is_empty() {
            series.label(grp.name.clone()).legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 16, y + 5)], color.filled())
            });
        }
    }
    if p.groups.iter().any(|g| !g.name.is_empty()) {
        chart
            .configure_series_labels()
            .label_font((FAMILY, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| plot_err(path, e))?;
    }
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

impl BarPlot {
    /// Draws `<stem>.svg` and `<stem>.png`; returns their paths.
    ///
    /// # Errors
    /// As [`LinePlot::write`].
    pub fn write(&self, stem: &Path) -> Result<Vec<PathBuf>> {
        let (svg, png) = (with_ext(stem, "svg"), with_ext(stem, "png"));
        write_both(stem, &|root| draw_bars(root, self, &svg), &|root| {
            draw_bars(root, self, &png)
        })
    }
}

impl LinePlot {
    /// The corner of the plot area where the legend covers the fewest data points (of the axes'
    /// transformed range `((x0, x1), (y0, y1))`): the upper right unless the data crowd it.
    fn legend_corner(&self, ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64))) -> SeriesLabelPosition {
        use SeriesLabelPosition as P;
        // The legend's share of the plot area, a line of text per series.
        let n = self.series.iter().filter(|s| !s.name.is_empty()).count() as f64;
        let (w, h) = (0.25, (0.045 * n + 0.03).min(0.6));
        let (sx, sy) = (x1 - x0, y1 - y0);
        let inside = |right: bool, upper: bool| -> usize {
            self.series
                .iter()
                .flat_map(|s| s.points.iter())
                .map(|&(x, y)| (tx(x, self.log_x), tx(y, self.log_y)))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .filter(|&(x, y)| {
                    let fx = (x - x0) / sx;
                    let fy = (y - y0) / sy;
                    let in_x = if right { fx >= 1.0 - w } else { fx <= w };
                    let in_y = if upper { fy >= 1.0 - h } else { fy <= h };
                    in_x && in_y
                })
                .count()
        };
        let corners = [
            (P::UpperRight, true, true),
            (P::UpperLeft, false, true),
            (P::LowerRight, true, false),
            (P::LowerLeft, false, false),
        ];
        corners
            .into_iter()
            .min_by_key(|&(_, r, u)| inside(r, u))
            .map_or(P::UpperRight, |c| c.0)
    }

    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let xs = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .chain(self.markers.iter().map(|m| m.x));
        let xr = finite_range(xs, self.log_x);
        let ys = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1));
        let (ylo, yhi) = finite_range(ys, self.log_y);
        // Head-room for the rows of marker labels: they take `rows` × MARKER_ROW_PX (+ a gap)
        // of the plot's height, the data the rest.
        let rows = self
            .marker_rows((tx(xr.0, self.log_x), tx(xr.1, self.log_x)))
            .iter()
            .map(|&(_, r)| r + 1)
            .max()
            .unwrap_or(0);
        if rows == 0 {
            return (xr, (ylo, yhi));
        }
        let share = ((rows as f64 * MARKER_ROW_PX + 6.0) / PLOT_PX.1).min(0.6);
        let (t0, t1) = (tx(ylo, self.log_y), tx(yhi, self.log_y));
        let top = t1 + (t1 - t0).max(f64::MIN_POSITIVE) * share / (1.0 - share);
        let yhi = if self.log_y { 10f64.powf(top) } else { top };
        (xr, (ylo, yhi))
    }

    /// Where each marker's label goes: (its left end on the transformed x axis, its row from the
    /// top). A label starts at its marker, or ends there when it would run past the right edge;
    /// it takes the first row where it overlaps no earlier label (widths from DejaVu Sans's
    /// ~0.55 em average advance).
    fn marker_rows(&self, (x0, x1): (f64, f64)) -> Vec<(f64, usize)> {
        let per_px = (x1 - x0) / PLOT_PX.0;
        let mut rows_end: Vec<f64> = Vec::new();
        self.markers
            .iter()
            .map(|m| {
                let x = tx(m.x, self.log_x);
                let width = (0.55 * MARKER_FONT_PX * m.label.chars().count() as f64 + 8.0) * per_px;
                let start = if x + width > x1 { x - width } else { x };
                let row = match rows_end.iter().position(|&end| start >= end) {
                    Some(r) => r,
                    None => {
                        rows_end.push(f64::NEG_INFINITY);
                        rows_end.len() - 1
                    }
                };
                rows_end[row] = start + width;
                (start, row)
            })
            .collect()
    }

    /// Draws `<stem>.svg` and `<stem>.png`; returns their paths.
    ///
    /// # Errors
    /// [`Error::Io`] when the folder cannot be made, [`Error::Plot`] when drawing fails.
    pub fn write(&self, stem: &Path) -> Result<Vec<PathBuf>> {
        let (svg, png) = (with_ext(stem, "svg"), with_ext(stem, "png"));
        write_both(stem, &|root| draw_line(root, self, &svg), &|root| {
            draw_line(root, self, &png)
        })
    }
}

impl ScatterPlot {
    /// Draws `<stem>.svg` and `<stem>.png`; returns their paths.
    ///
    /// # Errors
    /// As [`LinePlot::write`].
    pub fn write(&self, stem: &Path) -> Result<Vec<PathBuf>> {
        let (svg, png) = (with_ext(stem, "svg"), with_ext(stem, "png"));
        write_both(stem, &|root| draw_scatter(root, self, &svg), &|root| {
            draw_scatter(root, self, &png)
        })
    }
}

impl Trajectory3d {
    /// Draws `<stem>.svg` and `<stem>.png`; returns their paths.
    ///
    /// # Errors
    /// As [`LinePlot::write`].
    pub fn write(&self, stem: &Path) -> Result<Vec<PathBuf>> {
        let (svg, png) = (with_ext(stem, "svg"), with_ext(stem, "png"));
        write_both(stem, &|root| draw_3d(root, self, &svg), &|root| {
            draw_3d(root, self, &png)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plot_with(markers: &[(f64, &str)]) -> LinePlot {
        LinePlot {
            series: vec![Series {
                name: String::new(),
                points: vec![(0.0, 0.0), (100.0, 1.0)],
            }],
            markers: markers
                .iter()
                .map(|&(x, l)| Marker {
                    x,
                    label: l.to_string(),
                })
                .collect(),
            ..LinePlot::default()
        }
    }

    #[test]
    fn ticks_of_a_narrow_axis_far_from_zero_stay_distinct() {
        // A Poincaré section at 218.601 µm spanning 1 nm, a speed profile 2302 … 2305 rpm.
        for (lo, span) in [(218.601, 0.001), (2302.0, 3.0), (0.5, 2e-6), (-40.0, 0.05)] {
            let labels: Vec<String> = (0..=10)
                .map(|k| fmt_tick_in(lo + span * f64::from(k) / 10.0, span))
                .collect();
            let distinct: std::collections::BTreeSet<&String> = labels.iter().collect();
            assert_eq!(distinct.len(), labels.len(), "{labels:?}");
        }
        // A wide axis keeps the short labels.
        assert_eq!(fmt_tick_in(50.0, 100.0), "50");
        assert_eq!(fmt_tick_in(1.25, 10.0), "1.25");
        assert_eq!(fmt_tick_in(2304.0, 1000.0), "2304");
    }

    #[test]
    fn extension_is_appended_after_a_dot_in_the_stem() {
        let stem = Path::new("out/s1-light-b0.01_phase_plane");
        assert_eq!(
            with_ext(stem, "svg"),
            PathBuf::from("out/s1-light-b0.01_phase_plane.svg")
        );
        assert_eq!(with_ext(Path::new("a"), "png"), PathBuf::from("a.png"));
    }

    #[test]
    fn marker_labels_never_overlap_and_stay_inside_the_plot() {
        let long = "alarm acc_diff, acc_pinion, acc_ring";
        // Three close markers with long labels take three rows; a far one reuses the first.
        let p = plot_with(&[(10.0, long), (20.0, long), (30.0, "1xP"), (99.0, "5fm")]);
        let rows = p.marker_rows((0.0, 100.0));
        assert_eq!(rows.iter().map(|r| r.1).collect::<Vec<_>>(), [0, 1, 2, 0]);
        // A label that would run past the right edge ends at its marker instead.
        assert!(rows[3].0 < 99.0, "{rows:?}");
        // Within a row the labels are disjoint: each starts after the previous one's estimated end.
        let per_px = 100.0 / PLOT_PX.0;
        let width = |l: &str| (0.55 * MARKER_FONT_PX * l.chars().count() as f64 + 8.0) * per_px;
        for (i, (a, ra)) in rows.iter().enumerate() {
            for (b, rb) in rows.iter().skip(i + 1) {
                if ra == rb {
                    let la = &p.markers[i].label;
                    assert!(b >= &(a + width(la)) || a >= b, "{rows:?}");
                }
            }
        }
        // The rows get head-room above the data: three rows of 17 px need more than one.
        let ((_, _), (_, y_three)) = p.ranges();
        let ((_, _), (_, y_one)) = plot_with(&[(50.0, "1fm")]).ranges();
        let ((_, _), (_, y_none)) = plot_with(&[]).ranges();
        assert!(
            y_three > y_one && y_one > y_none,
            "{y_three} {y_one} {y_none}"
        );
    }
}
