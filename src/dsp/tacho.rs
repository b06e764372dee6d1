//! Tachometer channel → pinion-shaft timing: Schmitt-trigger edge detection with sub-sample
//! timing, glitch removal and missing-pulse repair, revolution times and speed; plus the speed
//! estimate from a vibration mesh tone when there is no tacho.
//!
//! | name | default | purpose |
//! |---|---|---|
//! | thresholds | 30 % / 70 % between the channel's 1st and 99th percentiles | Schmitt-trigger hysteresis; the edge time is the sub-sample crossing of their mid level |
//! | [`GLITCH_FRACTION`] | 0.5 | an edge closer than 0.5 × the local median interval to its neighbour is a glitch and is removed |
//! | [`GAP_MIN_RATIO`] | 1.5 | an interval longer than 1.5 × the local median is a gap (missing pulses) |
//! | [`GAP_INTEGER_TOLERANCE`] | 0.15 | a gap within 15 % of k × the local median (k ≥ 2) is repaired with k − 1 pulses |
//! | [`MIN_SAMPLES_PER_PULSE`] | 4 | a median pulse period shorter than 4 samples cannot be timed: [`DspError::SpeedTooHigh`] |
//! | [`MEDIAN_HALF_WINDOW`] | 4 | the local median is taken over 2·4 + 1 neighbouring intervals |
//!
//! Repaired pulses are placed on the shaft-angle curve (a monotone cubic through the surviving
//! pulses, see [`crate::dsp::order::ShaftAngle`]) at the missing pulse angles, i.e. evenly spaced in
//! angle; in time they follow the local speed trend (exact for a linear speed ramp).
//! A gap that is not near an integer multiple is reported but not repaired: it stays one long
//! interval (a real speed dip and a dropout cannot be told apart).

use crate::error::DspError;
use serde::{Deserialize, Serialize};

use crate::dsp::order::{ShaftAngle, check_positive, hann_periodic, real_fft};
use crate::dsp::validate;
use crate::error::{Error, Result};

/// An edge closer than this fraction of the local median interval is a glitch.
pub const GLITCH_FRACTION: f64 = 0.5;
/// An interval longer than this multiple of the local median interval is a gap.
pub const GAP_MIN_RATIO: f64 = 1.5;
/// Relative tolerance for a gap to count as an integer multiple k of the local median.
pub const GAP_INTEGER_TOLERANCE: f64 = 0.15;
/// Fewest samples per tacho pulse period that can be timed (median interval); fewer is [`DspError::SpeedTooHigh`].
pub const MIN_SAMPLES_PER_PULSE: f64 = 4.0;
/// Half-width (in intervals) of the local-median window.
pub const MEDIAN_HALF_WINDOW: usize = 4;

/// Options for reading a tacho channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TachoOptions {
    /// Pulses per pinion revolution (≥ 1).
    pub pulses_per_rev: u32,
    /// Re-arm (low) threshold in the channel's units; default 30 % between the 1st and 99th percentiles.
    pub threshold_low: Option<f64>,
    /// Trigger (high) threshold in the channel's units; default 70 % between the 1st and 99th percentiles.
    pub threshold_high: Option<f64>,
    /// Channel name used in error messages.
    pub channel: String,
}

impl Default for TachoOptions {
    fn default() -> Self {
        Self {
            pulses_per_rev: 1,
            threshold_low: None,
            threshold_high: None,
            channel: "tacho".into(),
        }
    }
}

/// Linear-interpolation percentile `p` (numpy's default) of `s`, which is reordered in place.
fn percentile(s: &mut [f64], p: f64) -> f64 {
    let pos = p / 100.0 * (s.len() - 1) as f64;
    let i = pos.floor() as usize;
    let len = s.len();
    let (_, &mut a, rest) = s.select_nth_unstable_by(i, f64::total_cmp);
    let b = if i + 1 < len {
        rest.iter().copied().min_by(f64::total_cmp).unwrap_or(a)
    } else {
        a
    };
    a + (pos - i as f64) * (b - a)
}

/// Schmitt-trigger thresholds (low, high) for a channel, in its units.
fn thresholds(samples: &[f64], opts: &TachoOptions) -> Result<(f64, f64)> {
    // Order statistics by selection (O(n)), the same values as from the sorted channel.
    let mut s = samples.to_vec();
    let min = s.iter().copied().min_by(f64::total_cmp).unwrap_or(0.0);
    let max = s.iter().copied().max_by(f64::total_cmp).unwrap_or(0.0);
    let (mut lo, mut hi) = (percentile(&mut s, 1.0), percentile(&mut s, 99.0));
    // Short-duty pulses (< 1 % high) vanish from the percentiles: fall back to min/max.
    if hi - lo <= 0.25 * (max - min) {
        lo = min;
        hi = max;
    }
    let low = opts.threshold_low.unwrap_or(lo + 0.3 * (hi - lo));
    let high = opts.threshold_high.unwrap_or(lo + 0.7 * (hi - lo));
    if max <= min {
        // A flat channel has no edges whatever the thresholds.
        return Err(Error::Dsp(DspError::NoTachoPulses {
            channel: opts.channel.clone(),
            threshold_low: low,
            threshold_high: high,
            min,
            max,
        }));
    }
    if !(low.is_finite() && high.is_finite() && low < high) {
        return Err(Error::InvalidArgument {
            name: "threshold_low / threshold_high".into(),
            value: format!("{low} / {high}"),
            allowed: "finite, low < high".into(),
        });
    }
    Ok((low, high))
}

/// Rising-edge times (s, sample i at t = i / `fs_hz`) of a tacho channel.
///
/// Schmitt trigger: an edge fires when the signal rises above the high threshold after having
/// been below the low threshold; its time is the linear interpolation of the crossing of the mid
/// level (low + high) / 2 between the two samples around it.
///
/// # Errors
/// [`DspError::NoTachoPulses`] when no rising edge is found, [`DspError::NonFinite`],
/// [`Error::TooShort`] for fewer than 2 samples, [`Error::InvalidArgument`] for bad thresholds or rate.
pub fn detect_edges(samples: &[f64], fs_hz: f64, opts: &TachoOptions) -> Result<Vec<f64>> {
    check_positive("fs_hz", fs_hz)?;
    if samples.len() < 2 {
        return Err(Error::TooShort {
            what: format!("tacho channel `{}` samples", opts.channel),
            needed: 2,
            got: samples.len(),
        });
    }
    validate::finite(samples, &format!("tacho channel `{}`", opts.channel))?;
    let (low, high) = thresholds(samples, opts)?;
    let mid = 0.5 * (low + high);
    let mut edges = Vec::new();
    let mut armed = false;
    let mut last_low = 0usize;
    for (i, &v) in samples.iter().enumerate() {
        if v < low {
            armed = true;
            last_low = i;
        } else if v > high && armed {
            armed = false;
            // Last mid-level crossing between the re-arm sample and this one.
            let mut j = i - 1;
            while j > last_low && samples[j] >= mid {
                j -= 1;
            }
            let (a, b) = (samples[j], samples[j + 1]);
            let frac = if b > a {
                ((mid - a) / (b - a)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            edges.push((j as f64 + frac) / fs_hz);
        }
    }
    if edges.is_empty() {
        let (min, max) = samples
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        return Err(Error::Dsp(DspError::NoTachoPulses {
            channel: opts.channel.clone(),
            threshold_low: low,
            threshold_high: high,
            min,
            max,
        }));
    }
    Ok(edges)
}

/// A gap in the pulse train (one or more pulses missing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissingPulse {
    /// Time of the pulse before the gap, in s.
    pub at_s: f64,
    /// Length of the gap, in s.
    pub gap_s: f64,
    /// Number of pulses missing (k − 1 for a gap of k local intervals; nearest integer if unrepaired).
    pub count: usize,
    /// Whether the missing pulses were inserted (gap within 15 % of an integer multiple).
    pub repaired: bool,
}

/// Pinion-shaft timing read from a tacho.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TachoResult {
    /// Pulse times after glitch removal and repair, in s.
    pub pulse_times_s: Vec<f64>,
    /// Start time of each revolution (every `pulses_per_rev`-th pulse), in s.
    pub rev_times_s: Vec<f64>,
    /// One speed per revolution: (mid-time of the revolution in s, mean speed in rpm).
    pub speed_rpm_per_rev: Vec<(f64, f64)>,
    /// Gaps found (repaired or not).
    pub missing_pulses: Vec<MissingPulse>,
    /// Times of the edges removed as glitches, in s.
    pub glitches: Vec<f64>,
    /// Whether any pulse was removed or inserted.
    pub repaired: bool,
}

/// Detect edges on a tacho channel and analyse them ([`detect_edges`] + [`analyze_pulse_times`]).
///
/// # Errors
/// As [`detect_edges`] and [`analyze_pulse_times`]; [`DspError::SpeedTooHigh`] when the median pulse
/// interval is shorter than [`MIN_SAMPLES_PER_PULSE`] samples (e.g. 60 pulses/rev at 3000 rpm and 4 kHz).
pub fn analyze_tacho(samples: &[f64], fs_hz: f64, opts: &TachoOptions) -> Result<TachoResult> {
    let edges = detect_edges(samples, fs_hz, opts)?;
    if edges.len() >= 3 && opts.pulses_per_rev > 0 {
        let mut d: Vec<f64> = edges.windows(2).map(|w| w[1] - w[0]).collect();
        d.sort_by(f64::total_cmp);
        let median_s = d[d.len() / 2];
        if median_s * fs_hz < MIN_SAMPLES_PER_PULSE {
            let per_rev = f64::from(opts.pulses_per_rev);
            return Err(Error::Dsp(DspError::SpeedTooHigh {
                speed_rpm: 60.0 / (median_s * per_rev),
                max_rpm: 60.0 * fs_hz / (MIN_SAMPLES_PER_PULSE * per_rev),
                sample_rate_hz: fs_hz,
                reason: format!(
                    "tacho channel `{}`: {} pulses/rev arrive every {:.2} samples; \
                     at least {MIN_SAMPLES_PER_PULSE} samples per pulse are needed to time them",
                    opts.channel,
                    opts.pulses_per_rev,
                    median_s * fs_hz
                ),
            }));
        }
    }
    analyze_pulse_times(&edges, opts.pulses_per_rev)
}

/// Median of `d[lo..=hi]` where the window of 2·[`MEDIAN_HALF_WINDOW`] + 1 intervals is centred on
/// `i` and shifted to stay inside `d`.
fn local_median(d: &[f64], i: usize) -> f64 {
    let w = 2 * MEDIAN_HALF_WINDOW + 1;
    let len = w.min(d.len());
    let start = i
        .saturating_sub(MEDIAN_HALF_WINDOW)
        .min(d.len().saturating_sub(len));
    let mut win: Vec<f64> = d[start..start + len].to_vec();
    win.sort_by(f64::total_cmp);
    let m = win.len() / 2;
    if win.len() % 2 == 1 {
        win[m]
    } else {
        0.5 * (win[m - 1] + win[m])
    }
}

fn remove_glitches(t: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mut kept = vec![t[0]];
    let mut glitches = Vec::new();
    for i in 1..t.len() {
        let c = t[i];
        let p = kept[kept.len() - 1];
        let m = local_median(&d, i - 1);
        if c - p >= GLITCH_FRACTION * m {
            kept.push(c);
            continue;
        }
        // One of p, c is spurious: drop the one whose removal leaves the more regular spacing.
        let drop_p = match (t.get(i + 1), kept.len() >= 2) {
            (Some(&next), true) => {
                let pp = kept[kept.len() - 2];
                (c - pp - m).abs() < (next - p - m).abs()
            }
            (Some(&next), false) => (next - c - m).abs() < (next - p - m).abs(),
            (None, true) => {
                let pp = kept[kept.len() - 2];
                (c - pp - m).abs() < (p - pp - m).abs()
            }
            (None, false) => false,
        };
        if drop_p {
            glitches.push(p);
            if let Some(last) = kept.last_mut() {
                *last = c;
            }
        } else {
            glitches.push(c);
        }
    }
    (kept, glitches)
}

/// Analyse pulse times (s): remove glitches, find and repair missing pulses, and derive revolution
/// times and per-revolution speed. `pulses_per_rev` pulses per pinion revolution.
///
/// # Errors
/// [`DspError::TooFewRevolutions`] when fewer than 2 complete revolutions remain,
/// [`Error::InvalidArgument`] for `pulses_per_rev` = 0 or times not strictly increasing.
pub fn analyze_pulse_times(pulse_times_s: &[f64], pulses_per_rev: u32) -> Result<TachoResult> {
    if pulses_per_rev == 0 {
        return Err(Error::InvalidArgument {
            name: "pulses_per_rev".into(),
            value: "0".into(),
            allowed: ">= 1".into(),
        });
    }
    let ppr = pulses_per_rev as usize;
    let too_few = |pulses: usize| {
        Error::Dsp(DspError::TooFewRevolutions {
            needed: 2,
            got: pulses.saturating_sub(1) / ppr,
        })
    };
    if pulse_times_s.len() < 3 {
        return Err(too_few(pulse_times_s.len()));
    }
    let nodes: Vec<f64> = (0..pulse_times_s.len()).map(|k| k as f64).collect();
    // Validates finiteness and strict increase.
    ShaftAngle::new(pulse_times_s, &nodes)?;

    let (kept, glitches) = remove_glitches(pulse_times_s);
    if kept.len() < 2 {
        return Err(too_few(kept.len()));
    }
    let d: Vec<f64> = kept.windows(2).map(|w| w[1] - w[0]).collect();
    let mut index = vec![0.0_f64];
    let mut missing = Vec::new();
    let mut fills: Vec<(usize, usize)> = Vec::new(); // (interval, k)
    for (j, &dj) in d.iter().enumerate() {
        let r = dj / local_median(&d, j);
        let mut step = 1.0;
        if r > GAP_MIN_RATIO {
            let k = r.round().max(2.0);
            let repaired = (r / k - 1.0).abs() <= GAP_INTEGER_TOLERANCE;
            if repaired {
                step = k;
                fills.push((j, k as usize));
            }
            missing.push(MissingPulse {
                at_s: kept[j],
                gap_s: dj,
                count: k as usize - 1,
                repaired,
            });
        }
        index.push(index[j] + step);
    }
    let mut pulses = kept.clone();
    if !fills.is_empty() {
        let curve = ShaftAngle::new(&kept, &index)?;
        for &(j, k) in &fills {
            for q in 1..k {
                pulses.push(curve.time_at(index[j] + q as f64));
            }
        }
        pulses.sort_by(f64::total_cmp);
    }
    let rev_times_s: Vec<f64> = pulses.iter().copied().step_by(ppr).collect();
    if rev_times_s.len() < 3 {
        return Err(too_few(pulses.len()));
    }
    let speed_rpm_per_rev = rev_times_s
        .windows(2)
        .map(|w| (0.5 * (w[0] + w[1]), 60.0 / (w[1] - w[0])))
        .collect();
    Ok(TachoResult {
        repaired: !glitches.is_empty() || !fills.is_empty(),
        pulse_times_s: pulses,
        rev_times_s,
        speed_rpm_per_rev,
        missing_pulses: missing,
        glitches,
    })
}

/// Speed on a uniform time grid at `fs_out_hz` from the first to the last revolution start:
/// (t in s, rpm), linear between per-revolution speeds (held beyond the first/last mid-time).
///
/// # Errors
/// [`DspError::TooFewRevolutions`] when the result holds no speed, [`Error::InvalidArgument`] for a bad rate.
pub fn speed_profile(tacho: &TachoResult, fs_out_hz: f64) -> Result<Vec<(f64, f64)>> {
    check_positive("fs_out_hz", fs_out_hz)?;
    let sp = &tacho.speed_rpm_per_rev;
    let (Some(&(t_first, rpm_first)), Some(&(t_last, rpm_last))) = (sp.first(), sp.last()) else {
        return Err(Error::Dsp(DspError::TooFewRevolutions {
            needed: 1,
            got: 0,
        }));
    };
    let (Some(&t0), Some(&t1)) = (tacho.rev_times_s.first(), tacho.rev_times_s.last()) else {
        return Err(Error::Dsp(DspError::TooFewRevolutions {
            needed: 1,
            got: 0,
        }));
    };
    let n = ((t1 - t0) * fs_out_hz).floor() as usize + 1;
    let mut out = Vec::with_capacity(n);
    let mut seg = 0usize;
    for i in 0..n {
        let t = t0 + i as f64 / fs_out_hz;
        let rpm = if t <= t_first {
            rpm_first
        } else if t >= t_last {
            rpm_last
        } else {
            while seg + 2 < sp.len() && sp[seg + 1].0 < t {
                seg += 1;
            }
            let (ta, ra) = sp[seg];
            let (tb, rb) = sp[seg + 1];
            ra + (rb - ra) * (t - ta) / (tb - ta)
        };
        out.push((t, rpm));
    }
    Ok(out)
}

/// Mean pinion speed over all complete revolutions, in rpm (revolutions / elapsed time).
///
/// # Errors
/// [`DspError::TooFewRevolutions`] when fewer than 1 revolution is recorded.
pub fn mean_speed_rpm(tacho: &TachoResult) -> Result<f64> {
    let r = &tacho.rev_times_s;
    match (r.first(), r.last()) {
        (Some(&a), Some(&b)) if r.len() >= 2 && b > a => Ok(60.0 * (r.len() - 1) as f64 / (b - a)),
        _ => Err(Error::Dsp(DspError::TooFewRevolutions {
            needed: 1,
            got: r.len().saturating_sub(1),
        })),
    }
}

/// A pinion speed estimated without a tacho.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedEstimate {
    /// Estimated pinion speed, in rpm.
    pub speed_rpm: f64,
    /// Always true: the speed is estimated from vibration, not measured by a tacho.
    pub estimated: bool,
    /// Frequency of the spectral peak used, in Hz.
    pub peak_hz: f64,
    /// Amplitude of the peak (Hann coherent gain corrected), in the unit of the signal.
    pub peak_amplitude: f64,
}

/// The arguments of a speed search in vibration: positive rate, order and speed, a search
/// fraction in (0, 1), ≥ 16 finite samples.
pub(crate) fn check_speed_search(
    x: &[f64],
    fs_hz: f64,
    mesh_order: f64,
    expected_rpm: f64,
    search_frac: f64,
) -> Result<()> {
    check_positive("fs_hz", fs_hz)?;
    check_positive("mesh_order", mesh_order)?;
    check_positive("expected_rpm", expected_rpm)?;
    if !(search_frac > 0.0 && search_frac < 1.0) {
        return Err(Error::InvalidArgument {
            name: "search_frac".into(),
            value: search_frac.to_string(),
            allowed: "0 < search_frac < 1".into(),
        });
    }
    if x.len() < 16 {
        return Err(Error::TooShort {
            what: "vibration samples".into(),
            needed: 16,
            got: x.len(),
        });
    }
    validate::finite(x, "vibration samples")?;
    Ok(())
}

/// Pinion speed from the vibration peak of order `mesh_order` (e.g. Z1 = 9): the largest spectral
/// peak within `expected_rpm` × (1 ± `search_frac`) × order / 60 Hz, located by a Hann-windowed
/// FFT zero-padded to ≥ 8× the record length and parabolic interpolation of the log-magnitude,
/// divided by the order. The fallback when there is no tacho; flagged `estimated`.
///
/// # Errors
/// [`DspError::SpeedTooHigh`] when the search band reaches above 0.45·fs,
/// [`DspError::NoSpectralPeak`] when the band maximum sits on its edge or the band is silent,
/// [`Error::InvalidArgument`], [`Error::TooShort`] (< 16 samples), [`DspError::NonFinite`].
pub fn estimate_speed_from_vibration(
    x: &[f64],
    fs_hz: f64,
    mesh_order: f64,
    expected_rpm: f64,
    search_frac: f64,
) -> Result<SpeedEstimate> {
    check_speed_search(x, fs_hz, mesh_order, expected_rpm, search_frac)?;
    let f_c = mesh_order * expected_rpm / 60.0;
    let (lo_hz, hi_hz) = (f_c * (1.0 - search_frac), f_c * (1.0 + search_frac));
    let limit = crate::dsp::order::NYQUIST_FRACTION * fs_hz;
    if hi_hz > limit {
        return Err(Error::Dsp(DspError::SpeedTooHigh {
            speed_rpm: expected_rpm * (1.0 + search_frac),
            max_rpm: limit * 60.0 / mesh_order,
            sample_rate_hz: fs_hz,
            reason: format!(
                "mesh order {mesh_order} search band reaches {hi_hz} Hz above 0.45·fs = {limit} Hz"
            ),
        }));
    }
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let w = hann_periodic(n);
    let nfft = (8 * n).next_power_of_two();
    let mut buf = vec![0.0; nfft];
    for (b, (xi, wi)) in buf.iter_mut().zip(x.iter().zip(w.iter())) {
        *b = (xi - mean) * wi;
    }
    let mag: Vec<f64> = real_fft(&buf)?
        .iter()
        .map(|&c| crate::dsp::fft::mag(c))
        .collect();
    let df = fs_hz / nfft as f64;
    let k_lo = (lo_hz / df).ceil() as usize;
    let k_hi = ((hi_hz / df).floor() as usize).min(mag.len() - 1);
    let no_peak = |reason: &str| {
        Error::Dsp(DspError::NoSpectralPeak {
            what: format!("mesh order {mesh_order}"),
            low_hz: lo_hz,
            high_hz: hi_hz,
            reason: reason.into(),
        })
    };
    if k_hi < k_lo + 2 {
        return Err(no_peak("band narrower than 3 FFT bins"));
    }
    let mut k = k_lo;
    for i in k_lo..=k_hi {
        if mag[i] > mag[k] {
            k = i;
        }
    }
    if mag[k] <= 0.0 {
        return Err(no_peak("no signal in the band"));
    }
    if k == k_lo || k == k_hi {
        return Err(no_peak("the band maximum sits on the band edge"));
    }
    let (a, b, c) = (mag[k - 1], mag[k], mag[k + 1]);
    let delta = if a > 0.0 && c > 0.0 {
        let (la, lb, lc) = (a.ln(), b.ln(), c.ln());
        let den = la - 2.0 * lb + lc;
        if den < 0.0 {
            0.5 * (la - lc) / den
        } else {
            0.0
        }
    } else {
        let den = a - 2.0 * b + c;
        if den < 0.0 { 0.5 * (a - c) / den } else { 0.0 }
    };
    let peak_hz = (k as f64 + delta) * df;
    let gain: f64 = w.iter().sum();
    Ok(SpeedEstimate {
        speed_rpm: peak_hz / mesh_order * 60.0,
        estimated: true,
        peak_hz,
        peak_amplitude: 2.0 * b / gain,
    })
}
