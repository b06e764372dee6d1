//! Analytic signal, Hilbert envelope, FFT band-pass and envelope spectrum (demodulation analysis).
//!
//! - The analytic signal is `scipy.signal.hilbert(x)`: X = FFT(x), keep DC (and Nyquist for even N)
//!   once, double the positive frequencies, zero the negative ones, inverse FFT. The whole record is
//!   treated as one period (circular), as in scipy.
//! - [`bandpass_fft`] is a **zero-phase brick-wall** filter in the frequency domain: bins with
//!   `low_hz <= f <= high_hz` kept unchanged, all others set to zero. It is circular too (no edge
//!   transient, but ringing of sharp events across the record); a sine on a bin inside the band
//!   passes exactly.
//! - [`envelope_spectrum`] = amplitude spectrum of the envelope of the band-passed signal.

use std::sync::Arc;

use realfft::RealToComplex;
use rustfft::Fft;
use rustfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::spectrum::{Spectrum, SpectrumOptions, amplitude_spectrum};
use super::validate;
use crate::error::{Error, Result};

/// A frequency band [low_hz, high_hz] in Hz, both edges included.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// Lower edge in Hz (>= 0).
    pub low_hz: f64,
    /// Upper edge in Hz (> low_hz, <= fs/2).
    pub high_hz: f64,
}

impl Band {
    /// Error unless 0 <= low_hz < high_hz <= fs/2 (Hz).
    fn check(self, sample_rate_hz: f64) -> Result<()> {
        let nyquist = sample_rate_hz / 2.0;
        if !(self.low_hz.is_finite() && self.low_hz >= 0.0 && self.low_hz < nyquist) {
            return Err(Error::InvalidArgument {
                name: "band.low_hz".to_string(),
                value: self.low_hz.to_string(),
                allowed: format!("0 <= low_hz < {nyquist} Hz (fs/2)"),
            });
        }
        if !(self.high_hz.is_finite() && self.high_hz > self.low_hz && self.high_hz <= nyquist) {
            return Err(Error::InvalidArgument {
                name: "band.high_hz".to_string(),
                value: self.high_hz.to_string(),
                allowed: format!("{} < high_hz <= {nyquist} Hz", self.low_hz),
            });
        }
        Ok(())
    }
}

/// Planned FFTs for the analytic signal of blocks of one length: reuse it block after block.
pub struct Hilbert {
    r2c: Arc<dyn RealToComplex<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    input: Vec<f64>,
    half: Vec<Complex64>,
    r2c_scratch: Vec<Complex64>,
    full: Vec<Complex64>,
    c2c_scratch: Vec<Complex64>,
}

impl std::fmt::Debug for Hilbert {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hilbert")
            .field("len", &self.input.len())
            .finish()
    }
}

impl Hilbert {
    /// Plan the analytic signal of `len`-sample blocks.
    ///
    /// # Errors
    /// [`Error::TooShort`] for `len == 0`.
    pub fn new(len: usize) -> Result<Self> {
        if len == 0 {
            return Err(Error::TooShort {
                what: "block for Hilbert".to_string(),
                needed: 1,
                got: 0,
            });
        }
        let r2c = super::fft::real_forward(len);
        let inverse = super::fft::complex_inverse(len);
        Ok(Self {
            input: r2c.make_input_vec(),
            half: r2c.make_output_vec(),
            r2c_scratch: r2c.make_scratch_vec(),
            full: vec![Complex64::new(0.0, 0.0); len],
            c2c_scratch: vec![Complex64::new(0.0, 0.0); inverse.get_inplace_scratch_len()],
            r2c,
            inverse,
        })
    }

    /// Block length in samples.
    pub fn len(&self) -> usize {
        self.input.len()
    }

    /// Always false: a planned block holds at least one sample.
    pub fn is_empty(&self) -> bool {
        self.input.is_empty()
    }

    /// Analytic signal x + i·H{x} of one block (x's unit), as `scipy.signal.hilbert`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `x.len()` differs from the planned length; [`DspError::NonFinite`].
    pub fn analytic(&mut self, x: &[f64]) -> Result<Vec<Complex64>> {
        self.run(x)?;
        Ok(self.full.clone())
    }

    /// Envelope |x + i·H{x}| of one block (x's unit), written into `out` (same length as `x`).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a length mismatch; [`DspError::NonFinite`].
    pub fn envelope_into(&mut self, x: &[f64], out: &mut [f64]) -> Result<()> {
        if out.len() != self.len() {
            return Err(Error::InvalidArgument {
                name: "envelope buffer length".to_string(),
                value: out.len().to_string(),
                allowed: format!("{} samples (the planned length)", self.len()),
            });
        }
        self.run(x)?;
        for (o, z) in out.iter_mut().zip(&self.full) {
            *o = super::fft::mag(*z);
        }
        Ok(())
    }

    /// Fill `self.full` with the analytic signal of `x`.
    fn run(&mut self, x: &[f64]) -> Result<()> {
        let n = self.len();
        if x.len() != n {
            return Err(Error::InvalidArgument {
                name: "block length".to_string(),
                value: x.len().to_string(),
                allowed: format!("{n} samples (the planned length)"),
            });
        }
        validate::finite(x, "signal for Hilbert")?;
        self.input.copy_from_slice(x);
        self.r2c
            .process_with_scratch(&mut self.input, &mut self.half, &mut self.r2c_scratch)
            .map_err(|e| fft_failure(&e))?;
        // scipy.signal.hilbert's h: 1 at DC (and at N/2 for even N), 2 for 0 < k < N/2, 0 above.
        let scale = 1.0 / n as f64;
        self.full.fill(Complex64::new(0.0, 0.0));
        for (k, (dst, &c)) in self.full.iter_mut().zip(&self.half).enumerate() {
            let h = if k == 0 || (n % 2 == 0 && k == n / 2) {
                1.0
            } else {
                2.0
            };
            *dst = c * (h * scale);
        }
        self.inverse
            .process_with_scratch(&mut self.full, &mut self.c2c_scratch);
        Ok(())
    }
}

fn fft_failure(e: &dyn std::fmt::Display) -> Error {
    Error::InvalidArgument {
        name: "fft buffers".to_string(),
        value: e.to_string(),
        allowed: "buffers of the planned length".to_string(),
    }
}

/// Analytic signal of `x` (x's unit), `scipy.signal.hilbert(x)`.
///
/// # Errors
/// [`Error::TooShort`] for an empty `x`; [`DspError::NonFinite`].
pub fn analytic_signal(x: &[f64]) -> Result<Vec<Complex64>> {
    validate::min_len(x, 1, "signal for analytic_signal")?;
    Hilbert::new(x.len())?.analytic(x)
}

/// Hilbert envelope |analytic signal| of `x` (x's unit), `np.abs(scipy.signal.hilbert(x))`.
///
/// # Errors
/// [`Error::TooShort`] for an empty `x`; [`DspError::NonFinite`].
pub fn envelope(x: &[f64]) -> Result<Vec<f64>> {
    validate::min_len(x, 1, "signal for envelope")?;
    let mut out = vec![0.0; x.len()];
    Hilbert::new(x.len())?.envelope_into(x, &mut out)?;
    Ok(out)
}

/// Zero-phase brick-wall band-pass of `x` sampled at `sample_rate_hz` (Hz) keeping `band` (x's unit).
///
/// # Errors
/// [`Error::TooShort`] for an empty `x`; [`DspError::NonFinite`]; [`Error::InvalidArgument`] for a bad
/// rate or a band outside 0 <= low < high <= fs/2.
pub fn bandpass_fft(x: &[f64], sample_rate_hz: f64, band: Band) -> Result<Vec<f64>> {
    validate::min_len(x, 1, "signal for bandpass_fft")?;
    validate::sample_rate(sample_rate_hz)?;
    band.check(sample_rate_hz)?;
    validate::finite(x, "signal for bandpass_fft")?;
    let n = x.len();
    let r2c = super::fft::real_forward(n);
    let c2r = super::fft::real_inverse(n);
    let mut input = x.to_vec();
    let mut spec = r2c.make_output_vec();
    r2c.process(&mut input, &mut spec)
        .map_err(|e| fft_failure(&e))?;
    let df = sample_rate_hz / n as f64;
    let scale = 1.0 / n as f64;
    for (k, c) in spec.iter_mut().enumerate() {
        let f = k as f64 * df;
        *c = if f >= band.low_hz && f <= band.high_hz {
            *c * scale
        } else {
            Complex64::new(0.0, 0.0)
        };
    }
    // DC and (even N) Nyquist bins of a real signal are real; clear any round-off imaginary part.
    spec[0].im = 0.0;
    if n % 2 == 0 {
        spec[n / 2].im = 0.0;
    }
    let mut out = c2r.make_output_vec();
    c2r.process(&mut spec, &mut out)
        .map_err(|e| fft_failure(&e))?;
    Ok(out)
}

/// `envelope(&bandpass_fft(x, sample_rate_hz, band))` at every `step`-th sample (samples 0,
/// step, 2·step, …; `step` divides `n`), from the forward real FFT `spec` of the `n` samples of x
/// (n/2 + 1 bins), with three FFTs fewer and one n/step long: the band-pass output's spectrum is
/// the band of `spec`, so its analytic signal is one inverse complex FFT of the band (DC and
/// Nyquist once, positive frequencies doubled); and decimation in time is folding in frequency
/// (the analytic signal at sample j·step is Σ_k Z_k e^{2πi k j/(n/step)}), so the band's bins are
/// summed modulo n/step. The samples are exact, not interpolated: equal to the two-step result
/// up to round-off.
///
/// # Errors
/// As [`bandpass_fft`] for the rate and the band; [`Error::InvalidArgument`] when `spec` does not
/// have n/2 + 1 bins, or `step` is 0 or does not divide `n`.
pub(crate) fn band_envelope_strided(
    spec: &[Complex64],
    n: usize,
    sample_rate_hz: f64,
    band: Band,
    step: usize,
) -> Result<Vec<f64>> {
    validate::sample_rate(sample_rate_hz)?;
    band.check(sample_rate_hz)?;
    if n == 0 || spec.len() != n / 2 + 1 {
        return Err(Error::InvalidArgument {
            name: "spectrum bins".to_string(),
            value: spec.len().to_string(),
            allowed: format!("n/2 + 1 = {} bins", n / 2 + 1),
        });
    }
    if step == 0 || n % step != 0 {
        return Err(Error::InvalidArgument {
            name: "envelope sample step".to_string(),
            value: step.to_string(),
            allowed: format!("a divisor of the signal length {n}"),
        });
    }
    let len = n / step;
    let df = sample_rate_hz / n as f64;
    let scale = 1.0 / n as f64;
    // Only the band's bins are visited (one bin of margin each side: the test below decides).
    let k_lo = ((band.low_hz / df).floor().max(0.0) as usize).saturating_sub(1);
    let k_hi = ((band.high_hz / df).ceil().max(0.0) as usize + 1).min(spec.len() - 1);
    let mut folded = vec![Complex64::new(0.0, 0.0); len];
    for (k, &c) in spec.iter().enumerate().take(k_hi + 1).skip(k_lo) {
        let f = k as f64 * df;
        if f >= band.low_hz && f <= band.high_hz {
            let edge = k == 0 || (n % 2 == 0 && k == n / 2);
            let c = if edge { Complex64::new(c.re, 0.0) } else { c };
            // bandpass_fft's 1/n cancels the Hilbert's forward FFT (×n); then its h/n.
            let h = if edge { 1.0 } else { 2.0 };
            folded[k % len] += c * (h * scale);
        }
    }
    let inverse = super::fft::complex_inverse(len);
    let mut scratch = vec![Complex64::new(0.0, 0.0); inverse.get_inplace_scratch_len()];
    inverse.process_with_scratch(&mut folded, &mut scratch);
    Ok(folded.into_iter().map(super::fft::mag).collect())
}

/// Envelope spectrum of `x` (Hz, x's unit): band-pass to `band`, Hilbert envelope, then the
/// amplitude spectrum of the envelope with `options` (use `Detrend::Mean` to drop the envelope's DC).
///
/// # Errors
/// As [`bandpass_fft`] and [`amplitude_spectrum`].
pub fn envelope_spectrum(
    x: &[f64],
    sample_rate_hz: f64,
    band: Band,
    options: SpectrumOptions,
) -> Result<Spectrum> {
    let filtered = bandpass_fft(x, sample_rate_hz, band)?;
    let env = envelope(&filtered)?;
    amplitude_spectrum(&env, sample_rate_hz, options)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mesh-like tone with sidebands plus a little broadband content, on 64 revolutions.
    fn signal(n: usize) -> Vec<f64> {
        let mut state = 0x2545_F491_4F6C_DD1D_u64;
        (0..n)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                let t = i as f64 / n as f64 * 64.0;
                let tau = std::f64::consts::TAU;
                (tau * 9.0 * t).sin() * (1.0 + 0.3 * (tau * t).cos()) + 0.2 * noise
            })
            .collect()
    }

    #[test]
    fn strided_envelope_is_every_step_th_sample_of_the_full_one() -> Result<()> {
        let (spr, revs) = (128usize, 64usize);
        let n = spr * revs;
        let x = signal(n);
        let r2c = crate::dsp::fft::real_forward(n);
        let (mut input, mut spec) = (x.clone(), r2c.make_output_vec());
        r2c.process(&mut input, &mut spec)
            .map_err(|e| fft_failure(&e))?;
        let band = Band {
            low_hz: 4.5,
            high_hz: 13.5,
        };
        let full = band_envelope_strided(&spec, n, spr as f64, band, 1)?;
        // The two-step definition it stands for.
        let two_step = envelope(&bandpass_fft(&x, spr as f64, band)?)?;
        let peak = full.iter().fold(0.0f64, |a, &v| a.max(v));
        for (a, b) in full.iter().zip(&two_step) {
            assert!((a - b).abs() <= 1e-12 * peak, "{a} vs {b}");
        }
        for step in [2usize, 4, 8, 16] {
            let s = band_envelope_strided(&spec, n, spr as f64, band, step)?;
            assert_eq!(s.len(), n / step);
            for (j, v) in s.iter().enumerate() {
                let want = full[j * step];
                assert!(
                    (v - want).abs() <= 1e-12 * peak,
                    "step {step} j {j}: {v} vs {want}"
                );
            }
        }
        assert!(matches!(
            band_envelope_strided(&spec, n, spr as f64, band, 3),
            Err(Error::InvalidArgument { .. })
        ));
        Ok(())
    }
}
