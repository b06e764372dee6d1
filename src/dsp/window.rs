//! Spectral windows: coefficients, coherent gain, noise gain and equivalent noise bandwidth.
//!
//! All windows are **periodic** (DFT-even), as `scipy.signal.get_window(name, n)` returns them
//! (`fftbins=True`, i.e. `sym=False`) and as `scipy.signal.welch` uses them: the symmetric window of
//! `n + 1` points with its last point dropped. For `n <= 1` the window is all ones, as in scipy.

use std::f64::consts::PI;
use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};

/// Flat-top coefficients a0..a4 (SRS / HFT, as in `scipy.signal.windows.flattop`).
const FLAT_TOP: [f64; 5] = [
    0.21557895,
    0.41663158,
    0.277263158,
    0.083578947,
    0.006947368,
];

/// One entry of the window cache: (window, length, coefficients).
type CacheEntry = (Window, usize, Arc<[f64]>);

/// A spectral window (periodic, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Window {
    /// All ones (boxcar): best frequency resolution, worst leakage.
    Rectangular,
    /// Hann (raised cosine, 0.5 − 0.5·cos): the general-purpose default.
    Hann,
    /// 5-term flat-top (SRS/HFT, scipy's `flattop`): amplitude-accurate for off-bin tones (≤ 0.01 dB scalloping).
    FlatTop,
}

impl Window {
    /// Cosine-sum coefficients a_k of w[i] = Σ (−1)^k a_k cos(2πk i / n) (dimensionless).
    fn cosine_terms(self) -> &'static [f64] {
        match self {
            Window::Rectangular => &[1.0],
            Window::Hann => &[0.5, 0.5],
            Window::FlatTop => &FLAT_TOP,
        }
    }

    /// The `n` periodic window coefficients (dimensionless; all ones for `n <= 1`).
    pub fn coefficients(self, n: usize) -> Vec<f64> {
        if n <= 1 {
            return vec![1.0; n];
        }
        let terms = self.cosine_terms();
        (0..n)
            .map(|i| {
                let phase = 2.0 * PI * i as f64 / n as f64;
                terms
                    .iter()
                    .enumerate()
                    .map(|(k, &a)| {
                        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                        sign * a * (k as f64 * phase).cos()
                    })
                    .sum()
            })
            .collect()
    }

    /// The `n` coefficients of [`Window::coefficients`], shared from a small process-wide cache
    /// (the last few (window, length) pairs): spectra of many channels and blocks of one length
    /// compute their window once.
    pub fn cached(self, n: usize) -> Arc<[f64]> {
        static CACHE: Mutex<Vec<CacheEntry>> = Mutex::new(Vec::new());
        const KEEP: usize = 8;
        if let Ok(c) = CACHE.lock()
            && let Some((_, _, w)) = c.iter().find(|(k, m, _)| *k == self && *m == n)
        {
            return Arc::clone(w);
        }
        let w: Arc<[f64]> = self.coefficients(n).into();
        if let Ok(mut c) = CACHE.lock() {
            if !c.iter().any(|(k, m, _)| *k == self && *m == n) {
                if c.len() >= KEEP {
                    c.remove(0);
                }
                c.push((self, n, Arc::clone(&w)));
            }
        }
        w
    }

    /// Coherent gain: mean of the `n` coefficients (dimensionless; 1 for rectangular, 0.5 for Hann).
    pub fn coherent_gain(self, n: usize) -> f64 {
        mean(&self.coefficients(n))
    }

    /// Noise (incoherent power) gain: mean of the squared coefficients (dimensionless; 0.375 for Hann).
    pub fn noise_gain(self, n: usize) -> f64 {
        let w = self.coefficients(n);
        mean(&w.iter().map(|v| v * v).collect::<Vec<_>>())
    }

    /// Equivalent noise bandwidth in bins: n·Σw² / (Σw)² (1 for rectangular, 1.5 for Hann, ≈3.77 for flat-top).
    pub fn enbw_bins(self, n: usize) -> f64 {
        let cg = self.coherent_gain(n);
        if cg == 0.0 {
            return f64::INFINITY;
        }
        self.noise_gain(n) / (cg * cg)
    }

    /// Lower-case name as used in files and by scipy-like tools (`rectangular`, `hann`, `flat_top`).
    pub fn name(self) -> &'static str {
        match self {
            Window::Rectangular => "rectangular",
            Window::Hann => "hann",
            Window::FlatTop => "flat_top",
        }
    }
}

/// Arithmetic mean; 0 for an empty slice (only used on window coefficients).
fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}
