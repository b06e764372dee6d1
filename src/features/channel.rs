//! The features of one channel of one block ([`analyze_channel`]): statistics, order amplitudes,
//! the mesh-band envelope line, TSA gear metrics on both shafts, wavelet-packet energies and the
//! Welch spectrum.

use super::speed::BlockSpeed;
use super::types::{
    ChannelFeatures, GearFeatures, OrderFeature, WAVELET, WAVELET_LEVEL, WaveletBand,
};
use crate::dsp::envelope::{Band, band_envelope_strided};
use crate::dsp::order::{
    AngleSignal, OrderSet, OrderSpectrum, OrderValue, hann_order_spectrum_from_fft,
    order_amplitudes, real_fft_owned,
};
use crate::dsp::spectrum::{Detrend, SpectrumAnalyzer, SpectrumOptions, amplitude_at};
use crate::dsp::stats::Moments;
use crate::dsp::tsa::{GearMetricsOptions, gear_metrics, gear_signals, tsa_from_angle};
use crate::dsp::tsa_gear::{GearTeeth, tsa_gear_shaft};
use crate::dsp::wavelet::{Mode, Order, band_edges_hz, packet_energy_fractions_finite};
use crate::dsp::window::Window;
use crate::error::DspError;
use crate::error::{Error, Result};
use crate::ingest::{ChannelKind, ChannelSpec};

/// Everything one channel of a block yields.
pub(super) struct ChannelOut {
    pub(super) features: ChannelFeatures,
    pub(super) residual: Option<Vec<f64>>,
    pub(super) gear_shaft_residual: Option<Vec<f64>>,
    pub(super) spectrum: Option<Vec<f64>>,
    pub(super) order_spectrum: OrderSpectrum,
    pub(super) moments: Moments,
}

/// Samples per revolution at which the mesh-band envelope is evaluated (when the angle signal
/// has more): the analytic signal is exact at those samples ([`band_envelope_strided`]), but
/// |z| is not band-limited (it has cusps where z nears 0), so the envelope's order-1 line
/// computed from fewer samples per revolution picks up |z|'s content at orders m ± 1. Measured
/// on the 150 channels of the bundled recordings against 128 samples/rev: at 64 the line moves
/// by a median 5e-4 of itself (at most 3 %, on a line at 1e-3 of the envelope mean, i.e. at its
/// noise level); at 32 by 3e-3 (at most 13 %). 128 vs 256 differ by a median 9e-5.
pub(super) const ENVELOPE_SAMPLES_PER_REV: usize = 64;

/// Sample step of the envelope for an angle signal of `spr` samples per revolution: the largest
/// divisor of `spr` that keeps at least [`ENVELOPE_SAMPLES_PER_REV`] samples per revolution.
fn envelope_step(spr: usize) -> usize {
    let mut step = 1;
    while spr % (2 * step) == 0 && spr / (2 * step) >= ENVELOPE_SAMPLES_PER_REV {
        step *= 2;
    }
    step
}

/// Hann amplitude (mean removed, one-sided, peak) of the envelope `env` (`revs` revolutions of
/// `spr` samples) at pinion order 1: the bin of `amplitude_spectrum(env, spr, Hann, Mean)` nearest
/// to order 1 (bin `revs`, exactly at order 1), as one DFT sum instead of a whole FFT. Its
/// twiddles repeat every revolution, so they are a table of `spr` entries.
fn envelope_order1(env: &[f64], spr: usize, revs: usize) -> Result<Option<f64>> {
    let n = env.len();
    if spr < 4 || revs == 0 || n != spr * revs {
        // Not the layout of the order analysis: the general path.
        let spec = crate::dsp::spectrum::amplitude_spectrum(
            env,
            spr as f64,
            SpectrumOptions {
                window: Window::Hann,
                detrend: Detrend::Mean,
            },
        )?;
        return Ok(amplitude_at(&spec, 1.0).ok());
    }
    let w = Window::Hann.cached(n);
    let window_sum: f64 = w.iter().sum();
    let offset = env.iter().sum::<f64>() / n as f64;
    let tw: Vec<(f64, f64)> = (0..spr)
        .map(|m| {
            let ph = 2.0 * std::f64::consts::PI * m as f64 / spr as f64;
            (ph.cos(), ph.sin())
        })
        .collect();
    // One partial sum per revolution, then their sum: round-off grows with revs, not n.
    let (mut re, mut im) = (0.0, 0.0);
    for (e, wv) in env.chunks_exact(spr).zip(w.chunks_exact(spr)) {
        let (mut r, mut i) = (0.0, 0.0);
        for ((&v, &wj), &(c, s)) in e.iter().zip(wv).zip(&tw) {
            let y = (v - offset) * wj;
            r += y * c;
            i -= y * s;
        }
        re += r;
        im += i;
    }
    let single = (re * re + im * im).sqrt() / window_sum;
    // Bin `revs` is neither DC nor Nyquist (spr >= 4): one-sided doubling.
    Ok(Some(2.0 * single))
}

/// The features of one channel of a block (`x` in the time domain, `full` on the angle grid of
/// `spr` samples per revolution), with what the drivers fold over blocks: the TSA residuals for
/// NA4, the Welch spectrum (when `frame_len` is given), the order spectrum and the moments.
#[allow(clippy::too_many_arguments)]
pub(super) fn analyze_channel(
    x: &[f64],
    spec: &ChannelSpec,
    fs: f64,
    speed: &BlockSpeed,
    full: AngleSignal,
    spr: usize,
    set: &OrderSet,
    frame_len: Option<usize>,
) -> Result<ChannelOut> {
    // One pass over the samples from memory (see Moments::of); the block statistics are
    // derived from the same mergeable moments as the recording's.
    let moments = Moments::of(x);
    let (stats, rms_ac) = moments.stats();
    // The TSA gear metrics describe the vibration of a gear mesh. A torque channel carries the
    // load (its drive/coast/float steps dominate any residual), so it gets none.
    let gears = if spec.kind == ChannelKind::Torque {
        GearOut::default()
    } else {
        gear_out(&full, set)?
    };
    analyze_channel_spectra(
        x,
        spec,
        fs,
        speed,
        full,
        spr,
        set,
        frame_len,
        (moments, stats, rms_ac),
        gears,
    )
}

/// The TSA gear metrics of one channel's angle signal on both shafts, with the residuals.
fn gear_out(full: &AngleSignal, set: &OrderSet) -> Result<GearOut> {
    let tsa = tsa_from_angle(full)?;
    let gopts = GearMetricsOptions::default();
    let gm = gear_metrics(&tsa, set.z_pinion, &gopts)?;
    let signals = gear_signals(&tsa, set.z_pinion, &gopts)?;
    let fin = |v: Option<f64>| v.filter(|x| x.is_finite());
    let features_of = |gm: &crate::dsp::tsa::GearMetrics| GearFeatures {
        fm0: fin(gm.fm0),
        fm4: fin(gm.fm4),
        m6a: fin(gm.m6a),
        m8a: fin(gm.m8a),
        er: fin(gm.er),
        slf: fin(gm.slf),
        na4: None,
    };
    let gear = features_of(&gm);
    // Gear shaft: the same pinion-angle signal interpolated onto gear revolutions (no second
    // resampling from the time signal); too few gear revolutions is `None`, not a failure.
    let (gear_shaft, gear_shaft_residual) = match set.z_gear {
        Some(zg) => match tsa_gear_shaft(
            full,
            GearTeeth {
                pinion: set.z_pinion,
                gear: zg,
            },
        ) {
            Ok(t) => {
                let gm = gear_metrics(&t, zg, &gopts)?;
                let r = gear_signals(&t, zg, &gopts)?.residual;
                let has = r.iter().any(|v| *v != 0.0);
                (Some(features_of(&gm)), has.then_some(r))
            }
            Err(Error::Dsp(DspError::TooFewRevolutions { .. })) => (None, None),
            Err(e) => return Err(e),
        },
        None => (None, None),
    };
    let has_residual = signals.residual.iter().any(|v| *v != 0.0);
    let residual = has_residual.then_some(signals.residual);
    Ok(GearOut {
        gear,
        gear_shaft,
        residual,
        gear_shaft_residual,
    })
}

/// The TSA gear metrics of a channel on both shafts, and the residuals NA4 is folded from.
#[derive(Default)]
struct GearOut {
    gear: GearFeatures,
    gear_shaft: Option<GearFeatures>,
    residual: Option<Vec<f64>>,
    gear_shaft_residual: Option<Vec<f64>>,
}

/// The spectral part of [`analyze_channel`] (order spectrum and amplitudes, envelope, wavelet
/// packets, Welch spectrum), given the moments and the gear metrics already computed.
#[allow(clippy::too_many_arguments)]
fn analyze_channel_spectra(
    x: &[f64],
    spec: &ChannelSpec,
    fs: f64,
    speed: &BlockSpeed,
    full: AngleSignal,
    spr: usize,
    set: &OrderSet,
    frame_len: Option<usize>,
    (moments, stats, rms_ac): (Moments, crate::dsp::Stats, f64),
    GearOut {
        gear,
        gear_shaft,
        residual,
        gear_shaft_residual,
    }: GearOut,
) -> Result<ChannelOut> {
    // Spectral work on the first 5-smooth number of revolutions (≥ 86 % of them; ≥ 90 % from 100
    // revolutions, ≥ 93 % from 1000): FFT lengths of
    // 2^a·3^b·5^c × spr are fast, while a prime revolution count would force Bluestein FFTs.
    let keep = smooth_count(full.revs);
    let angle_len = keep * spr;
    // One FFT of the unwindowed angle signal serves the Hann order spectrum (window applied in
    // the frequency domain) and the envelope's band-pass and Hilbert transform. The TSAs above
    // were the signal's last readers: the FFT works in its buffer.
    let mut data = full.data;
    data.truncate(angle_len);
    let angle_fft = real_fft_owned(data)?;
    let ospec = hann_order_spectrum_from_fft(&angle_fft, angle_len, keep);
    let orders = order_amplitudes(&ospec, set, speed.max, fs)?
        .into_iter()
        .map(|o| {
            let ratio = match o.value {
                OrderValue::Amplitude(a) if rms_ac > 0.0 => Some(a / rms_ac),
                _ => None,
            };
            OrderFeature {
                name: o.name,
                order: o.order,
                value: o.value,
                amplitude_over_rms: ratio.filter(|v| v.is_finite()),
            }
        })
        .collect();
    // Envelope around the mesh order, on the angle signal (its "rate" is samples per rev, so Hz
    // of the band-pass are orders here).
    let z = f64::from(set.z_pinion);
    let limit_order = (0.45 * fs / (speed.max / 60.0)).min(spr as f64 / 2.0);
    let half = (0.5 * z).max(2.5);
    let (lo, hi) = ((z - half).max(0.0), (z + half).min(limit_order));
    let (envelope_pinion_1x, envelope_band_orders) = if hi > lo + 2.0 && rms_ac > 0.0 {
        let band = Band {
            low_hz: lo,
            high_hz: hi,
        };
        let step = envelope_step(spr);
        let env = band_envelope_strided(&angle_fft, angle_len, spr as f64, band, step)?;
        (
            envelope_order1(&env, spr / step, keep)?.filter(|v| v.is_finite()),
            Some((lo, hi)),
        )
    } else {
        (None, None)
    };
    let wavelet_bands = if rms_ac > 0.0 {
        let ac: Vec<f64> = x.iter().map(|v| v - stats.mean).collect();
        match packet_energy_fractions_finite(
            &ac,
            WAVELET,
            Mode::Periodization,
            WAVELET_LEVEL,
            Order::Frequency,
        ) {
            Ok(fr) => Some(
                band_edges_hz(WAVELET_LEVEL, fs)
                    .into_iter()
                    .zip(fr)
                    .map(|((low_hz, high_hz), fraction)| WaveletBand {
                        low_hz,
                        high_hz,
                        fraction,
                    })
                    .collect(),
            ),
            Err(
                Error::Dsp(DspError::ZeroTotal { .. }) | Error::Dsp(DspError::LevelTooDeep { .. }),
            ) => None,
            Err(e) => return Err(e),
        }
    } else {
        None
    };
    let spectrum = if let Some(frame_len) = frame_len.filter(|&f| x.len() >= f) {
        let mut an = SpectrumAnalyzer::new(frame_len, fs, SpectrumOptions::default())?;
        let mut acc = vec![0.0; frame_len / 2 + 1];
        let mut tmp = vec![0.0; frame_len / 2 + 1];
        let step = (frame_len / 2).max(1);
        let mut count = 0usize;
        let mut start = 0usize;
        while start + frame_len <= x.len() {
            // `x` was checked finite with its block (`analyze_block`).
            an.process_finite_into(&x[start..start + frame_len], &mut tmp)?;
            for (a, t) in acc.iter_mut().zip(&tmp) {
                *a += t;
            }
            count += 1;
            start += step;
        }
        let c = count.max(1) as f64;
        Some(acc.into_iter().map(|a| a / c).collect())
    } else {
        None
    };
    Ok(ChannelOut {
        features: ChannelFeatures {
            channel: spec.name.clone(),
            kind: spec.kind,
            unit: spec.unit.clone(),
            stats,
            rms_ac,
            orders,
            envelope_pinion_1x,
            envelope_band_orders,
            gear,
            gear_shaft,
            wavelet_bands,
        },
        residual,
        gear_shaft_residual,
        spectrum,
        order_spectrum: ospec,
        moments,
    })
}

/// The largest n ≤ `revs` whose only prime factors are 2, 3 and 5 (`revs` itself when ≤ 1).
fn smooth_count(revs: usize) -> usize {
    let smooth = |mut n: usize| {
        for p in [2, 3, 5] {
            while n > 1 && n % p == 0 {
                n /= p;
            }
        }
        n == 1
    };
    (1..=revs).rev().find(|&n| smooth(n)).unwrap_or(revs)
}
