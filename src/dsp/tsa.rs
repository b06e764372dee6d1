//! Time-synchronous average (TSA) on the pinion shaft and the gear condition metrics computed from
//! it (after MATLAB `gearConditionMetrics` / `tsaregular` / `tsadifference` and
//! Lebold et al. 2000). The metrics apply to any shaft's TSA: the gear-shaft TSA is
//! [`crate::dsp::tsa_gear::tsa_gear_shaft`] (mesh order Z2 there).
//!
//! Decomposition, done on the FFT of the one-revolution TSA (bin k = shaft order k):
//! - the mean (order 0) is a sensor offset and belongs to none of the signals below;
//! - **regular** = shaft orders 1..=`shaft_orders` + mesh harmonics h·Z (h = 1..`mesh_harmonics`,
//!   default every harmonic below the TSA's Nyquist order `samples_per_rev / 2`); harmonics at or
//!   above the Nyquist order are skipped and listed in [`GearSignals::skipped_mesh_harmonics`];
//! - **residual** = TSA − mean − regular;
//! - **difference** = residual − the first-order (±1 … ±`sidebands`) sidebands h·Z ± j of each
//!   kept mesh harmonic.
//!
//! Zero handling: a signal whose RMS is at most [`ZERO_RELATIVE`] × RMS(TSA) is FFT round-off and
//! counts as zero; a metric whose denominator is zero is `None` (never NaN or inf); ER with a zero
//! difference signal is `Some(0.0)`.

use crate::error::DspError;
use serde::{Deserialize, Serialize};

use crate::dsp::order::{AngleSignal, angular_resample, real_fft, real_ifft};
use crate::dsp::validate;
use crate::error::{Error, Result};

/// Relative level (re RMS of the TSA) at or below which a signal counts as exactly zero.
pub const ZERO_RELATIVE: f64 = 1e-12;

/// A time-synchronous average over whole revolutions of one shaft: the pinion for [`tsa`] and
/// [`tsa_from_angle`], the gear for [`crate::dsp::tsa_gear::tsa_gear_shaft`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tsa {
    /// Samples per revolution of the averaged shaft.
    pub samples_per_rev: usize,
    /// Revolutions of the averaged shaft.
    pub revs_averaged: usize,
    /// One revolution of averaged signal, in the unit of the input (sample j at j / samples_per_rev rev).
    pub signal: Vec<f64>,
}

/// TSA of `x` (sample i at t = i / `fs_hz` s) on the shaft whose revolutions start at `rev_times_s`
/// (s): angular resampling to `samples_per_rev` samples per revolution, then the mean revolution.
///
/// # Errors
/// As [`angular_resample`].
pub fn tsa(x: &[f64], fs_hz: f64, rev_times_s: &[f64], samples_per_rev: usize) -> Result<Tsa> {
    let angle = angular_resample(x, fs_hz, rev_times_s, samples_per_rev)?;
    tsa_from_angle(&angle)
}

/// TSA of an angle signal: the mean of its revolutions.
///
/// # Errors
/// [`DspError::TooFewRevolutions`] for no revolution, [`Error::InvalidArgument`] when the data length
/// is not `revs × samples_per_rev`.
pub fn tsa_from_angle(angle: &AngleSignal) -> Result<Tsa> {
    let spr = angle.samples_per_rev;
    if angle.revs == 0 || spr == 0 {
        return Err(Error::Dsp(DspError::TooFewRevolutions {
            needed: 1,
            got: 0,
        }));
    }
    if angle.data.len() != angle.revs * spr {
        return Err(Error::InvalidArgument {
            name: "angle.data".into(),
            value: format!("{} samples", angle.data.len()),
            allowed: format!("revs × samples_per_rev = {}", angle.revs * spr),
        });
    }
    let mut signal = vec![0.0; spr];
    for rev in angle.data.chunks_exact(spr) {
        for (s, v) in signal.iter_mut().zip(rev) {
            *s += v;
        }
    }
    let inv = 1.0 / angle.revs as f64;
    signal.iter_mut().for_each(|s| *s *= inv);
    Ok(Tsa {
        samples_per_rev: spr,
        revs_averaged: angle.revs,
        signal,
    })
}

/// Options of the regular / residual / difference decomposition.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `shaft_orders` | 2 | shaft orders 1..=n kept in the regular signal (1×: eccentricity/unbalance, 2×: misalignment) |
/// | `mesh_harmonics` | `None` | mesh harmonics 1..=n in the regular signal; `None` = all below the TSA's Nyquist order |
/// | `sidebands` | 1 | sideband rank removed around each mesh harmonic for the difference signal |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GearMetricsOptions {
    /// Shaft orders 1..=n that belong to the regular signal.
    pub shaft_orders: usize,
    /// Mesh harmonics 1..=n in the regular signal; `None` = all below the TSA's Nyquist order.
    pub mesh_harmonics: Option<usize>,
    /// Sidebands ±1..=n shaft orders (of the TSA's shaft) around each mesh harmonic removed for the
    /// difference signal.
    pub sidebands: usize,
}

impl Default for GearMetricsOptions {
    fn default() -> Self {
        Self {
            shaft_orders: 2,
            mesh_harmonics: None,
            sidebands: 1,
        }
    }
}

/// The TSA split into its regular, residual and difference signals (one revolution each).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GearSignals {
    /// Regular signal (shaft orders + mesh harmonics), in the unit of the TSA.
    pub regular: Vec<f64>,
    /// Residual = TSA − mean − regular, in the unit of the TSA.
    pub residual: Vec<f64>,
    /// Difference = residual − first-order sidebands of each mesh harmonic, in the unit of the TSA.
    pub difference: Vec<f64>,
    /// Mesh harmonic numbers h kept (order h·Z below the TSA's Nyquist order).
    pub mesh_harmonics_used: Vec<usize>,
    /// Requested mesh harmonic numbers skipped because h·Z ≥ samples_per_rev / 2.
    pub skipped_mesh_harmonics: Vec<usize>,
    /// Amplitude of each kept mesh harmonic (one-sided, peak), in the unit of the TSA.
    pub mesh_amplitudes: Vec<f64>,
    /// Amplitudes of the sidebands at orders Z − 1 and Z + 1 (peak), when below the Nyquist order.
    pub first_sidebands: Option<(f64, f64)>,
}

/// Split a TSA into regular, residual and difference signals for a mesh of `z_mesh` teeth on the
/// TSA's shaft (see the module docs for the definitions).
///
/// # Errors
/// [`Error::InvalidArgument`] for `z_mesh` = 0, [`Error::TooShort`] for fewer than 8 samples per
/// revolution, [`DspError::NonFinite`].
pub fn gear_signals(tsa: &Tsa, z_mesh: u32, opts: &GearMetricsOptions) -> Result<GearSignals> {
    let n = tsa.signal.len();
    if z_mesh == 0 {
        return Err(Error::InvalidArgument {
            name: "z_mesh".into(),
            value: "0".into(),
            allowed: ">= 1 teeth".into(),
        });
    }
    if n < 8 {
        return Err(Error::TooShort {
            what: "TSA samples per revolution".into(),
            needed: 8,
            got: n,
        });
    }
    validate::finite(&tsa.signal, "TSA signal")?;
    let z = z_mesh as usize;
    let nyq = n / 2; // bins k < nyq are complex pairs; k = nyq (even n) is left to the residual
    let spec = real_fft(&tsa.signal)?;
    let max_h = opts.mesh_harmonics.unwrap_or((nyq.saturating_sub(1)) / z);
    let (used, skipped): (Vec<usize>, Vec<usize>) = (1..=max_h).partition(|h| h * z < nyq);

    let mut regular_bins = vec![false; spec.len()];
    let last_shaft_order = opts.shaft_orders.min(nyq.saturating_sub(1));
    regular_bins
        .iter_mut()
        .take(last_shaft_order + 1)
        .skip(1)
        .for_each(|b| *b = true);
    for &h in &used {
        regular_bins[h * z] = true;
    }
    let mut sideband_bins = vec![false; spec.len()];
    for &h in &used {
        for j in 1..=opts.sidebands {
            if h * z > j && !regular_bins[h * z - j] {
                sideband_bins[h * z - j] = true;
            }
            if h * z + j < nyq && !regular_bins[h * z + j] {
                sideband_bins[h * z + j] = true;
            }
        }
    }
    let masked = |keep: &dyn Fn(usize) -> bool| -> Result<Vec<f64>> {
        let s: Vec<_> = spec
            .iter()
            .enumerate()
            .map(|(k, &c)| if keep(k) { c } else { c * 0.0 })
            .collect();
        real_ifft(&s, n)
    };
    let regular = masked(&|k| regular_bins[k])?;
    let residual = masked(&|k| k != 0 && !regular_bins[k])?;
    let difference = masked(&|k| k != 0 && !regular_bins[k] && !sideband_bins[k])?;
    let amp = |k: usize| 2.0 * crate::dsp::fft::mag(spec[k]) / n as f64;
    let mesh_amplitudes = used.iter().map(|&h| amp(h * z)).collect();
    let first_sidebands = (z >= 2 && z + 1 < nyq).then(|| (amp(z - 1), amp(z + 1)));
    Ok(GearSignals {
        regular,
        residual,
        difference,
        mesh_harmonics_used: used,
        skipped_mesh_harmonics: skipped,
        mesh_amplitudes,
        first_sidebands,
    })
}

/// Gear condition metrics of one TSA (dimensionless; `None` where a denominator is zero).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GearMetrics {
    /// FM0 = peak-to-peak(TSA) / Σ mesh-harmonic amplitudes.
    pub fm0: Option<f64>,
    /// FM4 = N Σ(d−d̄)⁴ / [Σ(d−d̄)²]² of the difference signal d (Pearson kurtosis, normal = 3).
    pub fm4: Option<f64>,
    /// M6A = N² Σ(d−d̄)⁶ / [Σ(d−d̄)²]³.
    pub m6a: Option<f64>,
    /// M8A = N³ Σ(d−d̄)⁸ / [Σ(d−d̄)²]⁴.
    pub m8a: Option<f64>,
    /// ER = RMS(d) / RMS(regular); `Some(0.0)` when d is zero, `None` when the regular signal is.
    pub er: Option<f64>,
    /// SLF = (S₋₁ + S₊₁) / σ(TSA) at the first mesh harmonic.
    pub slf: Option<f64>,
    /// NA4 of this TSA alone (one segment: the Pearson kurtosis of the residual); see [`na4`].
    pub na4: Option<f64>,
    /// Mesh harmonic numbers used.
    pub mesh_harmonics_used: Vec<usize>,
    /// Requested mesh harmonic numbers skipped (at or above the TSA's Nyquist order).
    pub skipped_mesh_harmonics: Vec<usize>,
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Central moments Σ(x−x̄)^p for p = 2, 4, 6, 8.
fn central_sums(x: &[f64]) -> [f64; 4] {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let mut s = [0.0; 4];
    for v in x {
        let d2 = (v - mean) * (v - mean);
        s[0] += d2;
        s[1] += d2 * d2;
        s[2] += d2 * d2 * d2;
        s[3] += d2 * d2 * d2 * d2;
    }
    s
}

/// Gear condition metrics of a TSA for a mesh of `z_mesh` teeth (decomposition in the
/// module docs).
///
/// # Errors
/// As [`gear_signals`].
pub fn gear_metrics(tsa: &Tsa, z_mesh: u32, opts: &GearMetricsOptions) -> Result<GearMetrics> {
    let sig = gear_signals(tsa, z_mesh, opts)?;
    let x = &tsa.signal;
    let n = x.len() as f64;
    let tiny = ZERO_RELATIVE * rms(x);
    let is_zero = |v: f64| v <= tiny;

    let (min, max) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let mesh_sum: f64 = sig.mesh_amplitudes.iter().sum();
    let fm0 = (!is_zero(mesh_sum)).then(|| (max - min) / mesh_sum);

    let [d2, d4, d6, d8] = central_sums(&sig.difference);
    let d_zero = is_zero((d2 / n).sqrt());
    let fm4 = (!d_zero).then(|| n * d4 / (d2 * d2));
    let m6a = (!d_zero).then(|| n * n * d6 / (d2 * d2 * d2));
    let m8a = (!d_zero).then(|| n * n * n * d8 / (d2 * d2 * d2 * d2));

    let rms_reg = rms(&sig.regular);
    let rms_d = rms(&sig.difference);
    let er = if is_zero(rms_reg) {
        None
    } else if is_zero(rms_d) {
        Some(0.0)
    } else {
        Some(rms_d / rms_reg)
    };

    let [x2, ..] = central_sums(x);
    let sigma = (x2 / n).sqrt();
    let slf = match sig.first_sidebands {
        Some((lo, hi)) if !is_zero(sigma) => Some((lo + hi) / sigma),
        _ => None,
    };

    let [r2, r4, ..] = central_sums(&sig.residual);
    let na4 = (!is_zero((r2 / n).sqrt())).then(|| n * r4 / (r2 * r2));

    Ok(GearMetrics {
        fm0,
        fm4,
        m6a,
        m8a,
        er,
        slf,
        na4,
        mesh_harmonics_used: sig.mesh_harmonics_used,
        skipped_mesh_harmonics: sig.skipped_mesh_harmonics,
    })
}

/// NA4 over a run's segments (residual signals r_1..r_M, equal lengths N, oldest first):
/// N Σ(r_M − r̄_M)⁴ / [ (1/M) Σ_m Σ_n (r_mn − r̄_m)² ]², the kurtosis of the last segment's
/// residual normalized by the mean residual variance over the run (dimensionless).
///
/// Returns `Ok(None)` when the mean residual variance is zero.
///
/// # Errors
/// [`Error::TooShort`] for no segment or segments shorter than 4 samples,
/// [`Error::InvalidArgument`] for unequal lengths, [`DspError::NonFinite`].
pub fn na4(residual_segments: &[Vec<f64>]) -> Result<Option<f64>> {
    let Some(last) = residual_segments.last() else {
        return Err(Error::TooShort {
            what: "residual segments".into(),
            needed: 1,
            got: 0,
        });
    };
    let n = last.len();
    if n < 4 {
        return Err(Error::TooShort {
            what: "residual segment samples".into(),
            needed: 4,
            got: n,
        });
    }
    let mut var_sum = 0.0;
    for (m, seg) in residual_segments.iter().enumerate() {
        if seg.len() != n {
            return Err(Error::InvalidArgument {
                name: format!("residual_segments[{m}]"),
                value: format!("{} samples", seg.len()),
                allowed: format!("{n} samples, as the last segment"),
            });
        }
        validate::finite(seg, &format!("residual_segments[{m}]"))?;
        var_sum += central_sums(seg)[0];
    }
    let mean_var = var_sum / residual_segments.len() as f64;
    if mean_var <= f64::MIN_POSITIVE {
        return Ok(None);
    }
    let [_, r4, ..] = central_sums(last);
    let v = n as f64 * r4 / (mean_var * mean_var);
    Ok(v.is_finite().then_some(v))
}
