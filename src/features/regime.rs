//! Torque and regimes: the smoothed torque track fed frame by frame ([`TorqueTrack`]), its regime
//! runs, and the torque features of a block or of the recording ([`torque_features`]).

use super::types::{Regime, RegimeFractions, RegimeOptions, RegimeSegment, TorqueFeatures};
use crate::dsp::stats::Moments;
use crate::error::Result;

/// Smoothed torque: means over fixed frames, fed sample by sample (each sample once).
#[derive(Debug, Default)]
pub(super) struct TorqueTrack {
    /// Samples per frame.
    frame: usize,
    sum: f64,
    count: usize,
    next_index: usize,
    /// (frame centre in s, mean torque in N·m) of every complete frame.
    pub(super) points: Vec<(f64, f64)>,
}

impl TorqueTrack {
    /// An empty track of `frame` samples per frame.
    pub(super) fn new(frame: usize) -> Self {
        TorqueTrack {
            frame,
            ..TorqueTrack::default()
        }
    }

    /// Feeds samples `x` (rate `fs`, Hz) in order.
    pub(super) fn push(&mut self, x: &[f64], fs: f64) {
        for &v in x {
            self.sum += v;
            self.count += 1;
            if self.count == self.frame {
                self.emit(fs);
            }
        }
    }

    /// Closes the frame under way (also the last, partial one).
    pub(super) fn emit(&mut self, fs: f64) {
        if self.count > 0 {
            let centre = (self.next_index as f64 + 0.5 * self.count as f64) / fs;
            self.points.push((centre, self.sum / self.count as f64));
            self.next_index += self.count;
            self.sum = 0.0;
            self.count = 0;
        }
    }
}

/// Regime runs of the smoothed track `points`, runs shorter than `min_s` merged.
fn regime_runs(
    points: &[(f64, f64)],
    deadband: f64,
    frame_s: f64,
    min_s: f64,
) -> Vec<RegimeSegment> {
    let mut runs: Vec<RegimeSegment> = Vec::new();
    for &(t, v) in points {
        let r = Regime::of(v, deadband);
        let (a, b) = (t - 0.5 * frame_s, t + 0.5 * frame_s);
        match runs.last_mut() {
            Some(last) if last.regime == r => last.t_end_s = b,
            _ => runs.push(RegimeSegment {
                regime: r,
                t_start_s: a.max(0.0),
                t_end_s: b,
            }),
        }
    }
    // Merge short runs into the run before them (or the next, for a short first run).
    let mut merged: Vec<RegimeSegment> = Vec::new();
    for r in runs {
        let single = merged.len() == 1;
        match merged.last_mut() {
            Some(last) if r.t_end_s - r.t_start_s < min_s || last.regime == r.regime => {
                last.t_end_s = r.t_end_s;
            }
            Some(last) if last.t_end_s - last.t_start_s < min_s && single => {
                let start = last.t_start_s;
                *last = RegimeSegment {
                    t_start_s: start,
                    ..r
                };
            }
            _ => merged.push(r),
        }
    }
    merged
}

/// Torque and regime of `[t0, t1)` s: statistics from the moments `m`, regime shares and runs
/// from the smoothed track.
pub(super) fn torque_features(
    name: &str,
    m: Moments,
    track: &[(f64, f64)],
    t0: f64,
    t1: f64,
    deadband: f64,
    ropts: &RegimeOptions,
) -> Result<TorqueFeatures> {
    let (st, ripple) = m.stats();
    let pts: Vec<(f64, f64)> = track
        .iter()
        .copied()
        .filter(|&(t, _)| t >= t0 && t < t1)
        .collect();
    let mut fr = RegimeFractions::default();
    for &(_, v) in &pts {
        match Regime::of(v, deadband) {
            Regime::Drive => fr.drive += 1.0,
            Regime::Coast => fr.coast += 1.0,
            Regime::Float => fr.float += 1.0,
        }
    }
    let total = fr.drive + fr.coast + fr.float;
    if total > 0.0 {
        fr.drive /= total;
        fr.coast /= total;
        fr.float /= total;
    } else {
        // No complete smoothing frame: classify the block mean.
        match Regime::of(st.mean, deadband) {
            Regime::Drive => fr.drive = 1.0,
            Regime::Coast => fr.coast = 1.0,
            Regime::Float => fr.float = 1.0,
        }
    }
    let regime = if fr.drive >= fr.coast && fr.drive >= fr.float {
        Regime::Drive
    } else if fr.coast >= fr.float {
        Regime::Coast
    } else {
        Regime::Float
    };
    let mut segments = regime_runs(&pts, deadband, ropts.smoothing_s, ropts.min_segment_s);
    if let Some(f) = segments.first_mut() {
        f.t_start_s = f.t_start_s.max(t0);
    }
    if let Some(l) = segments.last_mut() {
        l.t_end_s = l.t_end_s.min(t1);
    }
    Ok(TorqueFeatures {
        channel: name.to_string(),
        torque_nm_mean: st.mean,
        torque_nm_min: m.min,
        torque_nm_max: m.max,
        torque_nm_ripple_rms: ripple,
        deadband_nm: deadband,
        regime,
        regime_fractions: fr,
        segments,
    })
}
