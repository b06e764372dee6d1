//! One-sided amplitude spectra and Welch power spectral densities, with the peak-reading helpers.
//!
//! Conventions (stated once, used everywhere in axlediag):
//! - [`Spectrum`] is **one-sided and amplitude-calibrated**: X = rfft(x·w), A = |X| / (N·cg) with cg
//!   the window's coherent gain, doubled on every bin except DC and (N even) Nyquist. A sine of
//!   amplitude A exactly on a bin peaks at A whatever the window. Units: those of the input.
//! - [`Psd`] is a **one-sided density** in unit²/Hz matching `scipy.signal.welch(x, fs, window,
//!   nperseg, noverlap, detrend, scaling='density', average='mean')`: per segment
//!   |rfft(detrend(x)·w)|² / (fs·Σw²), doubled except DC and Nyquist, averaged over segments.
//! - Any length works (realfft handles non-powers of two); windows are periodic ([`Window`]).

use crate::error::DspError;
use std::sync::Arc;

use realfft::RealToComplex;
use rustfft::num_complex::Complex;
use serde::{Deserialize, Serialize};

use super::validate;
use super::window::Window;
use crate::error::{Error, Result};

/// What is removed from the signal (or from each Welch segment) before windowing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detrend {
    /// Nothing removed (scipy `detrend=False`).
    None,
    /// The mean removed (scipy `detrend='constant'`).
    Mean,
}

/// Options of [`amplitude_spectrum`].
///
/// | field | default | purpose |
/// |---|---|---|
/// | `window` | `Hann` | spectral window |
/// | `detrend` | `Mean` | remove the mean first (keeps DC leakage out of the low bins) |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SpectrumOptions {
    /// Spectral window (periodic).
    pub window: Window,
    /// What to remove before windowing.
    pub detrend: Detrend,
}

impl Default for SpectrumOptions {
    fn default() -> Self {
        Self {
            window: Window::Hann,
            detrend: Detrend::Mean,
        }
    }
}

/// A one-sided, amplitude-calibrated spectrum (peak amplitude, in the input's unit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spectrum {
    /// Bin frequencies in Hz: k·fs/N for k = 0..=N/2.
    pub freq_hz: Vec<f64>,
    /// Peak amplitude per bin, in the input's unit (a sine of amplitude A on a bin reads A).
    pub amplitude: Vec<f64>,
    /// Number of samples transformed (N).
    pub n_fft: usize,
    /// Window used.
    pub window: Window,
}

impl Spectrum {
    /// Bin spacing in Hz (fs/N; 0 when the spectrum has a single bin).
    pub fn resolution_hz(&self) -> f64 {
        if self.freq_hz.len() > 1 {
            self.freq_hz[1] - self.freq_hz[0]
        } else {
            0.0
        }
    }

    /// Mean square of the signal (unit²) from the bins, Σ bin power / ENBW: exact (Parseval) for the
    /// rectangular window, a broadband estimate for the others.
    pub fn mean_square(&self) -> f64 {
        let n = self.n_fft;
        let power: f64 = self
            .amplitude
            .iter()
            .enumerate()
            .map(|(k, a)| {
                if k == 0 || (n % 2 == 0 && k == n / 2) {
                    a * a
                } else {
                    a * a / 2.0
                }
            })
            .sum();
        power / self.window.enbw_bins(n)
    }
}

/// A one-sided power spectral density (unit²/Hz), Welch-averaged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Psd {
    /// Bin frequencies in Hz: k·fs/segment_len for k = 0..=segment_len/2.
    pub freq_hz: Vec<f64>,
    /// Power spectral density per bin, unit²/Hz.
    pub density: Vec<f64>,
    /// Segment length in samples.
    pub segment_len: usize,
    /// Number of segments averaged.
    pub n_segments: usize,
}

impl Psd {
    /// Mean square (unit²) as ∫PSD df ≈ Σ density·Δf: the variance of a zero-mean broadband signal.
    pub fn mean_square(&self) -> f64 {
        let df = if self.freq_hz.len() > 1 {
            self.freq_hz[1] - self.freq_hz[0]
        } else {
            0.0
        };
        self.density.iter().sum::<f64>() * df
    }
}

/// A planned real FFT for blocks of one length: reuse it when computing spectra block after block.
pub struct SpectrumAnalyzer {
    sample_rate_hz: f64,
    options: SpectrumOptions,
    window: Arc<[f64]>,
    window_sum: f64,
    fft: Arc<dyn RealToComplex<f64>>,
    input: Vec<f64>,
    output: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl std::fmt::Debug for SpectrumAnalyzer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectrumAnalyzer")
            .field("len", &self.window.len())
            .field("sample_rate_hz", &self.sample_rate_hz)
            .field("options", &self.options)
            .finish()
    }
}

impl SpectrumAnalyzer {
    /// Plan spectra of `len`-sample blocks at `sample_rate_hz` (Hz).
    ///
    /// # Errors
    /// [`Error::TooShort`] for `len == 0`; [`Error::InvalidArgument`] for a rate that is not finite and > 0.
    pub fn new(len: usize, sample_rate_hz: f64, options: SpectrumOptions) -> Result<Self> {
        if len == 0 {
            return Err(Error::TooShort {
                what: "block for SpectrumAnalyzer".to_string(),
                needed: 1,
                got: 0,
            });
        }
        validate::sample_rate(sample_rate_hz)?;
        let window = options.window.cached(len);
        let window_sum = window.iter().sum();
        let fft = super::fft::real_forward(len);
        let input = fft.make_input_vec();
        let output = fft.make_output_vec();
        let scratch = fft.make_scratch_vec();
        Ok(Self {
            sample_rate_hz,
            options,
            window,
            window_sum,
            fft,
            input,
            output,
            scratch,
        })
    }

    /// Block length in samples.
    pub fn len(&self) -> usize {
        self.window.len()
    }

    /// Always false: a planned block holds at least one sample.
    pub fn is_empty(&self) -> bool {
        self.window.is_empty()
    }

    /// Bin frequencies in Hz (k·fs/N, k = 0..=N/2).
    pub fn freq_hz(&self) -> Vec<f64> {
        let n = self.len();
        (0..=n / 2)
            .map(|k| k as f64 * self.sample_rate_hz / n as f64)
            .collect()
    }

    /// Amplitude spectrum of one block (see the module docs for the calibration).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `x.len()` differs from the planned length; [`DspError::NonFinite`].
    pub fn process(&mut self, x: &[f64]) -> Result<Spectrum> {
        let mut amplitude = vec![0.0; self.len() / 2 + 1];
        self.process_into(x, &mut amplitude)?;
        Ok(Spectrum {
            freq_hz: self.freq_hz(),
            amplitude,
            n_fft: self.len(),
            window: self.options.window,
        })
    }

    /// Allocation-free twin of [`Self::process`]: writes the N/2 + 1 amplitudes (input unit) into `amplitude`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a length mismatch of `x` or `amplitude`; [`DspError::NonFinite`].
    pub fn process_into(&mut self, x: &[f64], amplitude: &mut [f64]) -> Result<()> {
        let n = self.len();
        if x.len() != n {
            return Err(Error::InvalidArgument {
                name: "block length".to_string(),
                value: x.len().to_string(),
                allowed: format!("{n} samples (the planned length)"),
            });
        }
        if amplitude.len() != n / 2 + 1 {
            return Err(Error::InvalidArgument {
                name: "amplitude buffer length".to_string(),
                value: amplitude.len().to_string(),
                allowed: format!("{} bins (N/2 + 1)", n / 2 + 1),
            });
        }
        validate::finite(x, "signal for amplitude spectrum")?;
        self.process_finite_into(x, amplitude)
    }

    /// [`Self::process_into`] for a block the caller has checked: `x.len()` and
    /// `amplitude.len()` are the planned ones and every sample is finite. Welch frames of an
    /// analysed channel overlap by half, so checking each frame again would read it twice more.
    pub(crate) fn process_finite_into(&mut self, x: &[f64], amplitude: &mut [f64]) -> Result<()> {
        let n = self.len();
        debug_assert!(x.len() == n && amplitude.len() == n / 2 + 1);
        let offset = match self.options.detrend {
            Detrend::None => 0.0,
            Detrend::Mean => super::stats::lanes_sum(x, |v| v) / n as f64,
        };
        for ((dst, &v), &w) in self.input.iter_mut().zip(x).zip(self.window.iter()) {
            *dst = (v - offset) * w;
        }
        self.fft
            .process_with_scratch(&mut self.input, &mut self.output, &mut self.scratch)
            .map_err(|e| fft_failure(&e))?;
        // One-sided: every bin doubled, then DC and (even N) Nyquist undone (branch-free loop).
        for (a, c) in amplitude.iter_mut().zip(&self.output) {
            *a = 2.0 * ((c.re * c.re + c.im * c.im).sqrt() / self.window_sum);
        }
        amplitude[0] *= 0.5;
        if n % 2 == 0 {
            amplitude[n / 2] *= 0.5;
        }
        Ok(())
    }
}

/// An FFT length mismatch can only come from a bug here: report it as an invalid argument.
fn fft_failure(e: &dyn std::fmt::Display) -> Error {
    Error::InvalidArgument {
        name: "fft buffers".to_string(),
        value: e.to_string(),
        allowed: "buffers of the planned length".to_string(),
    }
}

/// One-sided amplitude spectrum of the whole of `x` sampled at `sample_rate_hz` (Hz); amplitude in x's unit.
///
/// # Errors
/// [`Error::TooShort`] for an empty `x`; [`DspError::NonFinite`]; [`Error::InvalidArgument`] for a bad rate.
pub fn amplitude_spectrum(
    x: &[f64],
    sample_rate_hz: f64,
    options: SpectrumOptions,
) -> Result<Spectrum> {
    validate::min_len(x, 1, "signal for amplitude_spectrum")?;
    SpectrumAnalyzer::new(x.len(), sample_rate_hz, options)?.process(x)
}

/// Options of [`welch_psd`] (scipy.signal.welch's `nperseg`, `noverlap`, `window`, `detrend`).
///
/// | field | default | purpose | range |
/// |---|---|---|---|
/// | `segment_len` | 256 | samples per segment (`nperseg`) | 1..=signal length |
/// | `overlap` | 128 | samples shared by consecutive segments (`noverlap`) | 0..segment_len |
/// | `window` | `Hann` | window per segment | |
/// | `detrend` | `Mean` | per-segment detrend (`'constant'`) | |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WelchOptions {
    /// Samples per segment.
    pub segment_len: usize,
    /// Samples of overlap between consecutive segments.
    pub overlap: usize,
    /// Window applied to each segment.
    pub window: Window,
    /// What each segment has removed before windowing.
    pub detrend: Detrend,
}

impl Default for WelchOptions {
    fn default() -> Self {
        Self {
            segment_len: 256,
            overlap: 128,
            window: Window::Hann,
            detrend: Detrend::Mean,
        }
    }
}

/// Welch PSD of `x` sampled at `sample_rate_hz` (Hz): one-sided density in unit²/Hz (scipy.signal.welch).
///
/// Segments start every `segment_len − overlap` samples; trailing samples that do not fill a segment
/// are ignored, as in scipy.
///
/// # Errors
/// [`Error::InvalidArgument`] for `segment_len == 0`, `overlap >= segment_len` or a bad rate;
/// [`Error::TooShort`] when `x` is shorter than one segment; [`DspError::NonFinite`].
pub fn welch_psd(x: &[f64], sample_rate_hz: f64, options: WelchOptions) -> Result<Psd> {
    let WelchOptions {
        segment_len,
        overlap,
        window,
        detrend,
    } = options;
    validate::sample_rate(sample_rate_hz)?;
    if segment_len == 0 {
        return Err(Error::InvalidArgument {
            name: "segment_len".to_string(),
            value: "0".to_string(),
            allowed: ">= 1 sample".to_string(),
        });
    }
    if overlap >= segment_len {
        return Err(Error::InvalidArgument {
            name: "overlap".to_string(),
            value: overlap.to_string(),
            allowed: format!("0..{segment_len} samples (less than segment_len)"),
        });
    }
    validate::min_len(x, segment_len, "signal for welch_psd")?;
    validate::finite(x, "signal for welch_psd")?;

    let step = segment_len - overlap;
    let n_segments = (x.len() - overlap) / step;
    let w = window.cached(segment_len);
    let scale = 1.0 / (sample_rate_hz * w.iter().map(|v| v * v).sum::<f64>());
    let fft = super::fft::real_forward(segment_len);
    let mut input = fft.make_input_vec();
    let mut output = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    let n_bins = segment_len / 2 + 1;
    let mut density = vec![0.0; n_bins];

    for s in 0..n_segments {
        let seg = &x[s * step..s * step + segment_len];
        let offset = match detrend {
            Detrend::None => 0.0,
            Detrend::Mean => seg.iter().sum::<f64>() / segment_len as f64,
        };
        for ((dst, &v), &wv) in input.iter_mut().zip(seg).zip(w.iter()) {
            *dst = (v - offset) * wv;
        }
        fft.process_with_scratch(&mut input, &mut output, &mut scratch)
            .map_err(|e| fft_failure(&e))?;
        for (d, c) in density.iter_mut().zip(&output) {
            *d += c.norm_sqr() * scale;
        }
    }
    let last_doubled = if segment_len % 2 == 0 {
        n_bins - 1
    } else {
        n_bins
    };
    for (k, d) in density.iter_mut().enumerate() {
        *d /= n_segments as f64;
        if k >= 1 && k < last_doubled {
            *d *= 2.0;
        }
    }
    let freq_hz = (0..n_bins)
        .map(|k| k as f64 * sample_rate_hz / segment_len as f64)
        .collect();
    Ok(Psd {
        freq_hz,
        density,
        segment_len,
        n_segments,
    })
}

/// The largest bin within `tol_hz` of `f_hz`: (its frequency in Hz, its amplitude in the spectrum's unit).
///
/// # Errors
/// [`DspError::NoBinInRange`] when no bin lies in [f_hz − tol_hz, f_hz + tol_hz];
/// [`Error::InvalidArgument`] for a non-finite `f_hz` or a negative/non-finite `tol_hz`.
pub fn peak_near(spectrum: &Spectrum, f_hz: f64, tol_hz: f64) -> Result<(f64, f64)> {
    if !f_hz.is_finite() {
        return Err(Error::InvalidArgument {
            name: "f_hz".to_string(),
            value: f_hz.to_string(),
            allowed: "a finite frequency in Hz".to_string(),
        });
    }
    if !(tol_hz.is_finite() && tol_hz >= 0.0) {
        return Err(Error::InvalidArgument {
            name: "tol_hz".to_string(),
            value: tol_hz.to_string(),
            allowed: "a finite value >= 0 Hz".to_string(),
        });
    }
    let best = spectrum
        .freq_hz
        .iter()
        .zip(&spectrum.amplitude)
        .filter(|(f, _)| (**f - f_hz).abs() <= tol_hz)
        .fold(None::<(f64, f64)>, |best, (&f, &a)| match best {
            Some((_, ba)) if ba >= a => best,
            _ => Some((f, a)),
        });
    best.ok_or_else(|| no_bin(spectrum, f_hz, tol_hz))
}

/// Amplitude (spectrum's unit) of the bin nearest to `f_hz` (Hz).
///
/// # Errors
/// [`DspError::NoBinInRange`] when `f_hz` lies more than half a bin outside the spectrum's range.
pub fn amplitude_at(spectrum: &Spectrum, f_hz: f64) -> Result<f64> {
    let half_bin = spectrum.resolution_hz() / 2.0;
    peak_near(spectrum, f_hz, half_bin).and_then(|_| {
        let nearest = spectrum
            .freq_hz
            .iter()
            .zip(&spectrum.amplitude)
            .min_by(|a, b| (a.0 - f_hz).abs().total_cmp(&(b.0 - f_hz).abs()));
        nearest
            .map(|(_, &a)| a)
            .ok_or_else(|| no_bin(spectrum, f_hz, half_bin))
    })
}

fn no_bin(spectrum: &Spectrum, f_hz: f64, tol_hz: f64) -> Error {
    Error::Dsp(DspError::NoBinInRange {
        center_hz: f_hz,
        tol_hz,
        min_hz: spectrum.freq_hz.first().copied().unwrap_or(f64::NAN),
        max_hz: spectrum.freq_hz.last().copied().unwrap_or(f64::NAN),
    })
}
