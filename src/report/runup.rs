//! The figures of a speed sweep: the Campbell map of a channel ([`CampbellPlot`]: rpm on x,
//! frequency on y, amplitude as a dB colour scale, the named order lines drawn over it) and the
//! order cuts ([`OrderCutPlot`]: amplitude against rpm per order, one panel per channel).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot::{
    FAMILY, PALETTE, finite_range, fmt_tick, plot_err, title_size, with_ext, write_both_sized,
};
use crate::dsp::campbell::CampbellMap;
use crate::dsp::order_cut::OrderCut;
use crate::error::Result;

/// Dynamic range of the Campbell colour scale, dB below the map's largest amplitude: wide enough
/// for mesh sidebands and resonances 40–50 dB under the mesh line, narrow enough that the noise
/// floor does not take most of the colours.
pub const CAMPBELL_RANGE_DB: f64 = 60.0;

/// Most frequency rows drawn: the plot is ~500 px high, and each row is the largest amplitude of
/// the spectral bins it covers (so a line one bin wide never vanishes).
const MAX_ROWS: usize = 320;

/// Figure size of the Campbell map, px.
const CAMPBELL_SIZE: (u32, u32) = (1100, 680);

/// Nine equally spaced stops (0, 1/8, …, 1) approximating matplotlib's `viridis` colormap to
/// 8 bits (its ends, (68, 1, 84) and (253, 231, 37), and its middle (33, 145, 140) are the
/// published values; the stops between are rounded readings of it): monotone in lightness, so
/// the scale reads in grey and for colour-blind readers.
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 45, 123),
    (59, 82, 139),
    (44, 114, 142),
    (33, 145, 140),
    (40, 174, 128),
    (94, 201, 98),
    (173, 220, 48),
    (253, 231, 37),
];

/// The colour of `u` in [0, 1] on the viridis scale (linear between the stops).
fn viridis(u: f64) -> RGBColor {
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = u * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (f64::from(p) + f * (f64::from(q) - f64::from(p))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// An order line of a Campbell map: freq = order·rpm/60.
#[derive(Debug, Clone)]
pub struct OrderLine {
    /// Order, re pinion.
    pub order: f64,
    /// Label drawn at the line's end (e.g. `mesh 1×`).
    pub label: String,
}

/// A Campbell map figure.
#[derive(Debug, Clone)]
pub struct CampbellPlot<'a> {
    /// Title.
    pub title: String,
    /// The map.
    pub map: &'a CampbellMap,
    /// Unit of the amplitudes (for the colour bar's label).
    pub unit: String,
    /// Width of the map's rpm bins, rpm.
    pub bin_width_rpm: f64,
    /// Order lines drawn over the map.
    pub lines: Vec<OrderLine>,
}

impl CampbellPlot<'_> {
    /// Draws `<stem>.svg` and `<stem>.png`; returns their paths.
    ///
    /// # Errors
    /// [`crate::Error::Io`] when the folder cannot be made, [`crate::Error::Plot`] when drawing fails.
    pub fn write(&self, stem: &Path) -> Result<Vec<PathBuf>> {
        let (svg, png) = (with_ext(stem, "svg"), with_ext(stem, "png"));
        write_both_sized(
            stem,
            CAMPBELL_SIZE,
            &|root| draw_campbell(root, self, &svg),
            &|root| draw_campbell(root, self, &png),
        )
    }
}

/// Frequency rows of the map: (low edge Hz, high edge Hz, per rpm bin the largest amplitude of
/// the spectral bins in the row).
fn campbell_rows(map: &CampbellMap) -> Vec<(f64, f64, Vec<f64>)> {
    let nf = map.freq_hz.len();
    if nf < 2 {
        return Vec::new();
    }
    let df = map.freq_hz[1] - map.freq_hz[0];
    let group = nf.div_ceil(MAX_ROWS).max(1);
    (0..nf)
        .step_by(group)
        .map(|k0| {
            let k1 = (k0 + group).min(nf);
            let lo = map.freq_hz[k0] - 0.5 * df;
            let hi = map.freq_hz[k1 - 1] + 0.5 * df;
            let per_rpm = map
                .amplitude
                .iter()
                .map(|spec| spec[k0..k1].iter().copied().fold(0.0, f64::max))
                .collect();
            (lo.max(0.0), hi, per_rpm)
        })
        .collect()
}

fn draw_campbell<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    p: &CampbellPlot<'_>,
    path: &Path,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| plot_err(path, e);
    root.fill(&WHITE).map_err(err)?;
    let map = p.map;
    let half = 0.5 * p.bin_width_rpm;
    let x0 = map.rpm_centres.first().map_or(0.0, |c| c - half);
    let x1 = map
        .rpm_centres
        .last()
        .map_or(1.0, |c| c + half)
        .max(x0 + 1.0);
    let f_top = map.freq_hz.last().copied().unwrap_or(1.0).max(1.0);
    let peak = map
        .amplitude
        .iter()
        .flatten()
        .copied()
        .filter(|a| a.is_finite())
        .fold(0.0, f64::max);
    let to_db = |a: f64| {
        if peak > 0.0 && a > 0.0 {
            (20.0 * (a / peak).log10()).max(-CAMPBELL_RANGE_DB)
        } else {
            -CAMPBELL_RANGE_DB
        }
    };
    let (w, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(w.saturating_sub(130));
    let mut chart = ChartBuilder::on(&main)
        .caption(&p.title, (FAMILY, title_size(&p.title)))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(76)
        .build_cartesian_2d(x0..x1, 0.0..f_top)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("pinion speed, rpm")
        .y_desc("frequency, Hz")
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .x_label_formatter(&|v| fmt_tick(*v))
        .y_label_formatter(&|v| fmt_tick(*v))
        .draw()
        .map_err(err)?;
    let rows = campbell_rows(map);
    let mut cells = Vec::with_capacity(rows.len() * map.rpm_centres.len());
    for (lo, hi, per_rpm) in &rows {
        for (c, a) in map.rpm_centres.iter().zip(per_rpm) {
            let u = 1.0 + to_db(*a) / CAMPBELL_RANGE_DB;
            cells.push(Rectangle::new(
                [(c - half, *lo), (c + half, hi.min(f_top))],
                viridis(u).filled(),
            ));
        }
    }
    chart.draw_series(cells).map_err(err)?;
    // Order lines, clipped where they leave the frequency range, labelled at their end.
    for (i, l) in p.lines.iter().enumerate() {
        if !(l.order.is_finite() && l.order > 0.0) {
            continue;
        }
        let at = |rpm: f64| l.order * rpm / 60.0;
        if at(x0) >= f_top {
            continue;
        }
        let end_rpm = x1.min(f_top * 60.0 / l.order);
        // Thin and half transparent: the map's own line must stay visible under it.
        chart
            .draw_series(LineSeries::new(
                vec![(x0, at(x0)), (end_rpm, at(end_rpm))],
                WHITE.mix(0.55).stroke_width(1),
            ))
            .map_err(err)?;
        // Labels of lines that leave through the top sit just under it, staggered so that
        // neighbouring lines' labels do not overlap; the others at the right edge.
        let (lx, ly) = if end_rpm < x1 {
            (
                end_rpm - 0.01 * (x1 - x0),
                f_top * (0.97 - 0.04 * (i % 2) as f64),
            )
        } else {
            (x1 - 0.09 * (x1 - x0), at(x1) + 0.015 * f_top)
        };
        let style = (FAMILY, 15).into_font().color(&WHITE);
        let anchor = plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Right,
            plotters::style::text_anchor::VPos::Center,
        );
        chart
            .draw_series(std::iter::once(Text::new(
                l.label.clone(),
                (lx, ly.min(f_top * 0.98)),
                style.pos(anchor),
            )))
            .map_err(err)?;
    }
    draw_colour_bar(&bar, &p.unit, peak, path)?;
    root.present().map_err(err)?;
    Ok(())
}

/// The colour bar: dB re the map's largest amplitude, which the label gives in the channel unit.
fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    unit: &str,
    peak: f64,
    path: &Path,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| plot_err(path, e);
    let mut chart = ChartBuilder::on(area)
        .margin_top(56)
        .margin_bottom(64)
        .margin_right(8)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..1.0, -CAMPBELL_RANGE_DB..0.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(format!("dB re {} {unit}", fmt_tick(peak)))
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 14))
        .y_labels(7)
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()
        .map_err(err)?;
    let steps = 120;
    chart
        .draw_series((0..steps).map(|s| {
            let lo = -CAMPBELL_RANGE_DB + CAMPBELL_RANGE_DB * s as f64 / steps as f64;
            let hi = lo + CAMPBELL_RANGE_DB / steps as f64;
            Rectangle::new(
                [(0.0, lo), (1.0, hi)],
                viridis(1.0 + (0.5 * (lo + hi)) / CAMPBELL_RANGE_DB).filled(),
            )
        }))
        .map_err(err)?;
    Ok(())
}

/// One panel of an [`OrderCutPlot`]: a channel's cuts.
#[derive(Debug, Clone)]
pub struct CutPanel<'a> {
    /// Channel name (the panel's caption).
    pub channel: String,
    /// Unit of the amplitudes.
    pub unit: String,
    /// The cuts, each with its legend text.
    pub cuts: Vec<(&'a OrderCut, String)>,
}

/// The order cuts of several channels: one panel per channel, one line per order.
#[derive(Debug, Clone)]
pub struct OrderCutPlot<'a> {
    /// Title (over the first panel).
    pub title: String,
    /// The panels, top to bottom.
    pub panels: Vec<CutPanel<'a>>,
}

/// Height of one order-cut panel, px.
const PANEL_PX: u32 = 420;
/// Width of the legend strip right of each order-cut panel, px.
const LEGEND_PX: u32 = 200;

impl OrderCutPlot<'_> {
    /// Draws `<stem>.svg` and `<stem>.png`; returns their paths.
    ///
    /// # Errors
    /// [`crate::Error::Io`] when the folder cannot be made, [`crate::Error::Plot`] when drawing fails.
    pub fn write(&self, stem: &Path) -> Result<Vec<PathBuf>> {
        let (svg, png) = (with_ext(stem, "svg"), with_ext(stem, "png"));
        let size = (1100, 50 + PANEL_PX * self.panels.len().max(1) as u32);
        write_both_sized(stem, size, &|root| draw_cuts(root, self, &svg), &|root| {
            draw_cuts(root, self, &png)
        })
    }
}

fn draw_cuts<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    p: &OrderCutPlot<'_>,
    path: &Path,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| plot_err(path, e);
    root.fill(&WHITE).map_err(err)?;
    let root = root
        .titled(&p.title, (FAMILY, title_size(&p.title)))
        .map_err(err)?;
    let areas = root.split_evenly((p.panels.len().max(1), 1));
    let rpm = p.panels.iter().flat_map(|p| {
        p.cuts
            .iter()
            .flat_map(|(c, _)| c.rpm_centres.iter().copied())
    });
    let (x0, x1) = finite_range(rpm, false);
    for (
        area,
        CutPanel {
            channel,
            unit,
            cuts,
        },
    ) in areas.iter().zip(&p.panels)
    {
        let (w, _) = area.dim_in_pixel();
        let (plot_area, legend_area) = area.split_horizontally(w.saturating_sub(LEGEND_PX));
        let amps = cuts.iter().flat_map(|(c, _)| c.amplitude.iter().copied());
        let (y0, y1) = finite_range(amps, true);
        let (ly0, ly1) = (y0.log10(), y1.log10());
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(channel.as_str(), (FAMILY, 17))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(84)
            .build_cartesian_2d(x0..x1, ly0..ly1)
            .map_err(err)?;
        // About one label per decade, so that the log axis reads 0.001, 0.01, 0.1, 1.
        let decades = ((ly1 - ly0).ceil() as usize + 1).max(2);
        chart
            .configure_mesh()
            .x_desc("pinion speed, rpm")
            .y_desc(format!("order amplitude (peak), {unit}"))
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 15))
            .y_labels(decades)
            .x_label_formatter(&|v| fmt_tick(*v))
            .y_label_formatter(&|v| fmt_tick(10f64.powf(*v)))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        for (i, (cut, label)) in cuts.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let pts: Vec<(f64, f64)> = cut
                .rpm_centres
                .iter()
                .zip(&cut.amplitude)
                .filter(|(_, a)| a.is_finite() && **a > 0.0)
                .map(|(r, a)| (*r, a.log10()))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(pts.into_iter().map(|q| Circle::new(q, 2, color.filled())))
                .map_err(err)?;
            // The legend beside the panel, where it hides no data.
            let y = 60 + 24 * i as i32;
            legend_area
                .draw(&PathElement::new(
                    vec![(4, y), (28, y)],
                    color.stroke_width(3),
                ))
                .map_err(err)?;
            legend_area
                .draw(&Text::new(
                    label.clone(),
                    (34, y - 8),
                    (FAMILY, 14).into_font().color(&BLACK),
                ))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}
