//! The standard figures of one model run (paper Fig. 4–15 style): relative-velocity time
//! response and spectrum with mesh harmonics marked, 2-D phase plane x–ẋ, 3-D trajectory
//! (x, ẋ, t) and the Poincaré section.

use std::path::{Path, PathBuf};

use crate::dsp::spectrum::{SpectrumOptions, amplitude_spectrum};
use crate::error::Result;
use crate::model::chaos::Descriptors;
use crate::model::simulate::Trajectory;
use crate::report::plot::{LinePlot, Marker, ScatterPlot, Series, Trajectory3d};

/// What the figures are of: used in titles.
#[derive(Debug, Clone)]
pub struct Case {
    /// Short case title, e.g. `n = 1311 rpm, Tp = 284 N·m, b = 0.1 mm`.
    pub title: String,
    /// Mesh frequency, Hz.
    pub mesh_hz: f64,
    /// Start of the steady state, s.
    pub transient_s: f64,
}

/// Highest mesh harmonic marked on spectra.
pub const MARKED_HARMONICS: usize = 6;

/// Rows from `start_s` on, at most `max_points` of them (evenly thinned).
fn window(traj: &Trajectory, start_s: f64, end_s: f64, max_points: usize) -> Vec<usize> {
    let idx: Vec<usize> = (0..traj.len())
        .filter(|&i| traj.t_s[i] >= start_s && traj.t_s[i] <= end_s)
        .collect();
    let step = idx.len().div_ceil(max_points.max(1)).max(1);
    idx.into_iter().step_by(step).collect()
}

/// The amplitude spectrum of ẋ after the transient: (frequency Hz, amplitude m/s).
///
/// # Errors
/// [`crate::Error::TooShort`] when nothing is left after the transient.
pub fn xdot_spectrum(traj: &Trajectory, transient_s: f64) -> Result<Vec<(f64, f64)>> {
    let first = traj
        .t_s
        .iter()
        .position(|&t| t >= transient_s)
        .unwrap_or(traj.len());
    let v = &traj.xdot_m_s[first..];
    let spec = amplitude_spectrum(v, traj.sample_rate_hz, SpectrumOptions::default())?;
    Ok(spec.freq_hz.into_iter().zip(spec.amplitude).collect())
}

/// Writes every figure of a run into `dir` with `prefix`; returns the files written.
///
/// # Errors
/// [`crate::Error::Io`] or [`crate::Error::Plot`] naming the file.
pub fn run_figures(
    traj: &Trajectory,
    desc: &Descriptors,
    case: &Case,
    dir: &Path,
    prefix: &str,
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let t_end = traj.t_s.last().copied().unwrap_or(0.0);
    let mesh_period = 1.0 / case.mesh_hz;
    // Time response: the last 20 mesh periods, as the paper's "response in time domain".
    let t0 = (t_end - 20.0 * mesh_period).max(case.transient_s.min(t_end));
    let rows = window(traj, t0, t_end, 4000);
    files.extend(
        LinePlot {
            title: format!("Relative vibration velocity ẋ — {}", case.title),
            x_label: "time t (s)".into(),
            y_label: "ẋ (m/s)".into(),
            series: vec![Series {
                name: String::new(),
                points: rows
                    .iter()
                    .map(|&i| (traj.t_s[i], traj.xdot_m_s[i]))
                    .collect(),
            }],
            ..LinePlot::default()
        }
        .write(&dir.join(format!("{prefix}xdot_time")))?,
    );
    // Spectrum of ẋ with mesh harmonics marked.
    let spec = xdot_spectrum(traj, case.transient_s)?;
    let f_max = case.mesh_hz * (MARKED_HARMONICS as f64 + 0.5);
    let peak = spec.iter().map(|p| p.1).fold(0.0, f64::max);
    let floor = peak * 1e-5;
    files.extend(
        LinePlot {
            title: format!("Spectrum of ẋ (amplitude, Hann) — {}", case.title),
            x_label: "frequency (Hz)".into(),
            y_label: "amplitude of ẋ (m/s)".into(),
            series: vec![Series {
                name: String::new(),
                points: spec
                    .iter()
                    .filter(|p| p.0 > 0.0 && p.0 <= f_max)
                    .map(|&(f, a)| (f, a.max(floor)))
                    .collect(),
            }],
            markers: (1..=MARKED_HARMONICS)
                .map(|h| Marker {
                    x: h as f64 * case.mesh_hz,
                    label: format!("{h}×fm"),
                })
                .collect(),
            log_y: true,
            ..LinePlot::default()
        }
        .write(&dir.join(format!("{prefix}xdot_spectrum")))?,
    );
    // Phase plane over the last 40 mesh periods of the steady state, every integration step:
    // thinning a fast orbit draws different chords on each pass and blurs a period-1 ellipse.
    let rows = window(
        traj,
        (t_end - 40.0 * mesh_period).max(case.transient_s.min(t_end)),
        t_end,
        60_000,
    );
    files.extend(
        LinePlot {
            title: format!("2-D phase plane — {}", case.title),
            x_label: "x, dynamic transmission error (µm)".into(),
            y_label: "ẋ (m/s)".into(),
            series: vec![Series {
                name: String::new(),
                points: rows
                    .iter()
                    .map(|&i| (traj.x_m[i] * 1e6, traj.xdot_m_s[i]))
                    .collect(),
            }],
            ..LinePlot::default()
        }
        .write(&dir.join(format!("{prefix}phase_plane")))?,
    );
    // 3-D trajectory over the last 20 mesh periods.
    let rows = window(traj, t0, t_end, 6000);
    files.extend(
        Trajectory3d {
            title: format!("3-D trajectory (x, ẋ, t) — {}", case.title),
            labels: ["x (µm)".into(), "ẋ (m/s)".into(), "t (s)".into()],
            points: rows
                .iter()
                .map(|&i| (traj.x_m[i] * 1e6, traj.xdot_m_s[i], traj.t_s[i]))
                .collect(),
        }
        .write(&dir.join(format!("{prefix}trajectory_3d")))?,
    );
    // Poincaré section.
    files.extend(
        ScatterPlot {
            title: format!(
                "Poincaré section ({}, {} points) — {}",
                desc.regime.label(),
                desc.poincare.len(),
                case.title
            ),
            x_label: "x (µm)".into(),
            y_label: "ẋ (m/s)".into(),
            groups: vec![Series {
                name: String::new(),
                points: desc.poincare.iter().map(|p| (p[0] * 1e6, p[1])).collect(),
            }],
            radius: 3,
            ..ScatterPlot::default()
        }
        .write(&dir.join(format!("{prefix}poincare")))?,
    );
    Ok(files)
}
