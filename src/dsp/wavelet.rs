//! Daubechies wavelets (db1–db10), PyWavelets-exact single-level DWT and the wavelet packet tree.
//!
//! Everything here reproduces PyWavelets (1.8.0 checked, `tools/peer_refs.py`):
//! - filters: `dec_lo` from [`super::wavelet_filters`]; `dec_hi[k] = (−1)^(k+1) · dec_lo[L−1−k]`;
//! - [`dwt`]: `pywt.dwt(x, w, mode)`, i.e. out[o] = Σ_j h[j]·x̃[s + 2o − j] (a true convolution,
//!   keeping every second sample) where x̃ is the extended signal and
//!   - [`Mode::Symmetric`]: half-sample symmetric extension (… x1 x0 | x0 x1 … x_{N−1} | x_{N−1} x_{N−2} …,
//!     repeated as often as a long filter needs), s = 1, output length ⌊(N + L − 1)/2⌋;
//!   - [`Mode::Periodization`]: an odd N is first extended by repeating the last sample, then taken
//!     as periodic; s = ⌊L/2⌋, output length ⌈N/2⌉;
//! - [`WaveletPacket`]: `pywt.WaveletPacket(x, w, mode).get_level(k, order)`, node paths of 'a'
//!   (approximation, low-pass) and 'd' (detail, high-pass); `Order::Natural` is lexicographic
//!   (a < d), `Order::Frequency` is PyWavelets' `'freq'` (Gray-code) order, in which node i of level
//!   k covers about [i, i+1]·fs/2^(k+1) ([`band_edges_hz`]);
//! - [`dwt_max_level`]: `pywt.dwt_max_level(len, dec_len)`.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::validate;
use super::wavelet_filters as filters;
use crate::error::{Error, Result};

/// Names accepted by [`Wavelet::from_str`].
const ALLOWED: &str = "db1, db2, db3, db4, db5, db6, db7, db8, db9, db10";

/// A Daubechies wavelet with N vanishing moments (filter length 2N).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wavelet {
    /// db1 (Haar), 2 taps.
    Db1,
    /// db2, 4 taps.
    Db2,
    /// db3, 6 taps.
    Db3,
    /// db4, 8 taps.
    Db4,
    /// db5, 10 taps.
    Db5,
    /// db6, 12 taps.
    Db6,
    /// db7, 14 taps.
    Db7,
    /// db8, 16 taps.
    Db8,
    /// db9, 18 taps.
    Db9,
    /// db10, 20 taps.
    Db10,
}

impl Wavelet {
    /// All supported wavelets, db1 to db10.
    pub const ALL: [Wavelet; 10] = [
        Wavelet::Db1,
        Wavelet::Db2,
        Wavelet::Db3,
        Wavelet::Db4,
        Wavelet::Db5,
        Wavelet::Db6,
        Wavelet::Db7,
        Wavelet::Db8,
        Wavelet::Db9,
        Wavelet::Db10,
    ];

    /// The Daubechies order N (vanishing moments) of dbN.
    pub fn order(self) -> usize {
        self.dec_lo().len() / 2
    }

    /// PyWavelets name, e.g. `"db4"`.
    pub fn name(self) -> &'static str {
        match self {
            Wavelet::Db1 => "db1",
            Wavelet::Db2 => "db2",
            Wavelet::Db3 => "db3",
            Wavelet::Db4 => "db4",
            Wavelet::Db5 => "db5",
            Wavelet::Db6 => "db6",
            Wavelet::Db7 => "db7",
            Wavelet::Db8 => "db8",
            Wavelet::Db9 => "db9",
            Wavelet::Db10 => "db10",
        }
    }

    /// Decomposition low-pass filter (PyWavelets `dec_lo`, 2N taps, dimensionless).
    pub fn dec_lo(self) -> &'static [f64] {
        match self {
            Wavelet::Db1 => &filters::DB1_DEC_LO,
            Wavelet::Db2 => &filters::DB2_DEC_LO,
            Wavelet::Db3 => &filters::DB3_DEC_LO,
            Wavelet::Db4 => &filters::DB4_DEC_LO,
            Wavelet::Db5 => &filters::DB5_DEC_LO,
            Wavelet::Db6 => &filters::DB6_DEC_LO,
            Wavelet::Db7 => &filters::DB7_DEC_LO,
            Wavelet::Db8 => &filters::DB8_DEC_LO,
            Wavelet::Db9 => &filters::DB9_DEC_LO,
            Wavelet::Db10 => &filters::DB10_DEC_LO,
        }
    }

    /// Decomposition high-pass filter (PyWavelets `dec_hi`): dec_hi[k] = (−1)^(k+1)·dec_lo[L−1−k].
    pub fn dec_hi(self) -> Vec<f64> {
        let lo = self.dec_lo();
        let len = lo.len();
        (0..len)
            .map(|k| {
                let v = lo[len - 1 - k];
                if k % 2 == 0 { -v } else { v }
            })
            .collect()
    }

    /// Filter length L = 2N in taps (PyWavelets `dec_len`).
    pub fn dec_len(self) -> usize {
        self.dec_lo().len()
    }
}

impl fmt::Display for Wavelet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Wavelet {
    type Err = Error;

    /// Parse a PyWavelets name, `"db1"`..`"db10"` (case-insensitive).
    fn from_str(name: &str) -> Result<Self> {
        let lower = name.trim().to_ascii_lowercase();
        Wavelet::ALL
            .into_iter()
            .find(|w| w.name() == lower)
            .ok_or_else(|| Error::UnsupportedWavelet {
                name: name.to_string(),
                allowed: ALLOWED.to_string(),
            })
    }
}

/// Signal extension mode at the edges (PyWavelets `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// `'periodization'`: periodic, ⌈N/2⌉ coefficients per band, orthogonal (energy-preserving for even N).
    Periodization,
    /// `'symmetric'`: half-sample symmetric extension, ⌊(N + L − 1)/2⌋ coefficients per band.
    Symmetric,
}

impl Mode {
    /// PyWavelets name (`"periodization"`, `"symmetric"`).
    pub fn name(self) -> &'static str {
        match self {
            Mode::Periodization => "periodization",
            Mode::Symmetric => "symmetric",
        }
    }
}

/// Number of coefficients per band of one DWT level of `len` samples with a `filter_len`-tap filter (`pywt.dwt_coeff_len`).
pub fn dwt_coeff_len(len: usize, filter_len: usize, mode: Mode) -> usize {
    match mode {
        Mode::Periodization => len.div_ceil(2),
        Mode::Symmetric => (len + filter_len - 1) / 2,
    }
}

/// Deepest useful level for `len` samples and a `filter_len`-tap filter (`pywt.dwt_max_level`):
/// ⌊log2(len / (filter_len − 1))⌋, 0 when len < filter_len − 1.
pub fn dwt_max_level(len: usize, filter_len: usize) -> usize {
    if filter_len <= 1 || len < filter_len - 1 {
        return 0;
    }
    let ratio = len / (filter_len - 1);
    (usize::BITS - 1 - ratio.leading_zeros()) as usize
}

/// Approximation and detail coefficients of one DWT level (signal unit × filter gain).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dwt {
    /// Approximation (low-pass) coefficients, PyWavelets `cA`.
    pub approx: Vec<f64>,
    /// Detail (high-pass) coefficients, PyWavelets `cD`.
    pub detail: Vec<f64>,
}

/// One DWT level of `x`, exactly `pywt.dwt(x, wavelet, mode)`.
///
/// # Errors
/// [`Error::TooShort`] for an empty `x`; [`Error::NonFinite`].
pub fn dwt(x: &[f64], wavelet: Wavelet, mode: Mode) -> Result<Dwt> {
    validate::min_len(x, 1, "signal for dwt")?;
    validate::finite(x, "signal for dwt")?;
    let hi = wavelet.dec_hi();
    Ok(Dwt {
        approx: convolve_down(x, wavelet.dec_lo(), mode),
        detail: convolve_down(x, &hi, mode),
    })
}

/// PyWavelets' downsampling convolution of a non-empty `x` with `h` under `mode`.
fn convolve_down(x: &[f64], h: &[f64], mode: Mode) -> Vec<f64> {
    let n = x.len();
    let taps = h.len();
    let out_len = dwt_coeff_len(n, taps, mode);
    // Output o is Σ_j h[j]·x̃[s + 2o − j]; s = 1 (symmetric) or ⌊L/2⌋ (periodization).
    let s = match mode {
        Mode::Symmetric => 1,
        Mode::Periodization => taps / 2,
    };
    // x̃ read directly (no extension) for outputs o0..o1: s + 2o + 1 ≥ L and s + 2o < N.
    let o0 = (taps.saturating_sub(1 + s)).div_ceil(2).min(out_len);
    let o1 = n.saturating_sub(s).div_ceil(2).clamp(o0, out_len);
    let mut out = vec![0.0; out_len];
    let edge = |o: usize| match mode {
        Mode::Symmetric => {
            // x̃ has period 2N: x̃[m] = x[r] for r = m mod 2N < N, else x[2N − 1 − r].
            let period = 2 * n as isize;
            dot_extended(h, s + 2 * o, |m: isize| {
                let r = m.rem_euclid(period) as usize;
                if r < n { x[r] } else { x[2 * n - 1 - r] }
            })
        }
        Mode::Periodization => {
            // Odd N: append x[N−1]; then periodic with the even period.
            let padded = (n + n % 2) as isize;
            dot_extended(h, s + 2 * o, |m: isize| {
                let r = m.rem_euclid(padded) as usize;
                if r < n { x[r] } else { x[n - 1] }
            })
        }
    };
    for (o, v) in out.iter_mut().enumerate().take(o0) {
        *v = edge(o);
    }
    for (o, v) in out.iter_mut().enumerate().skip(o1) {
        *v = edge(o);
    }
    // Interior: four outputs at a time (independent sums, each still j ascending as in
    // PyWavelets, so the values are those of the one-at-a-time loop).
    let interior = &mut out[o0..o1];
    let mut chunks = interior.chunks_exact_mut(4);
    let mut o = o0;
    for c in &mut chunks {
        let i = s + 2 * o;
        let w = &x[i + 1 - taps..i + 7];
        let mut acc = [-0.0_f64; 4];
        for (j, &hj) in h.iter().enumerate() {
            let b = taps - 1 - j;
            acc[0] += hj * w[b];
            acc[1] += hj * w[b + 2];
            acc[2] += hj * w[b + 4];
            acc[3] += hj * w[b + 6];
        }
        c.copy_from_slice(&acc);
        o += 4;
    }
    for v in chunks.into_remainder() {
        let i = s + 2 * o;
        let w = &x[i + 1 - taps..=i];
        let mut acc = -0.0_f64;
        for (hj, xv) in h.iter().zip(w.iter().rev()) {
            acc += hj * xv;
        }
        *v = acc;
        o += 1;
    }
    out
}

/// Σ_j h[j]·x̃[i − j], j ascending as in PyWavelets, with x̃ read through `extended`.
fn dot_extended(h: &[f64], i: usize, extended: impl Fn(isize) -> f64) -> f64 {
    h.iter()
        .enumerate()
        .map(|(j, &c)| c * extended(i as isize - j as isize))
        .sum()
}

/// Order of the nodes of one packet level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Order {
    /// Lexicographic paths, 'a' < 'd' (PyWavelets `'natural'`).
    Natural,
    /// Increasing frequency band, Gray-code paths (PyWavelets `'freq'`).
    Frequency,
}

/// One node of a wavelet packet level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Path from the root: one 'a' (low-pass) or 'd' (high-pass) per level, e.g. `"aad"`.
    pub path: String,
    /// The node's coefficients (signal unit × filter gain).
    pub coefficients: Vec<f64>,
}

impl Node {
    /// Energy Σ c² of the coefficients (signal unit²).
    pub fn energy(&self) -> f64 {
        self.coefficients.iter().map(|c| c * c).sum()
    }
}

/// Node paths of `level` in natural (lexicographic, a < d) order; `[""]` for level 0.
pub fn natural_paths(level: usize) -> Vec<String> {
    (0..1usize << level).map(|i| path_of(i, level)).collect()
}

/// Node paths of `level` in PyWavelets' `'freq'` (Gray-code) order; `[""]` for level 0.
pub fn frequency_paths(level: usize) -> Vec<String> {
    (0..1usize << level)
        .map(|p| path_of(gray(p), level))
        .collect()
}

/// Gray code of `p`: the natural index of the node in frequency position `p`.
fn gray(p: usize) -> usize {
    p ^ (p >> 1)
}

/// Path of natural index `i` at `level`: bits from the most significant, 0 → 'a', 1 → 'd'.
fn path_of(i: usize, level: usize) -> String {
    (0..level)
        .rev()
        .map(|bit| if (i >> bit) & 1 == 0 { 'a' } else { 'd' })
        .collect()
}

/// Band edges in Hz of the `2^level` frequency-ordered nodes: band i = [i, i+1]·fs/2^(level+1).
pub fn band_edges_hz(level: usize, sample_rate_hz: f64) -> Vec<(f64, f64)> {
    let count = 1usize << level;
    let width = sample_rate_hz / 2.0 / count as f64;
    (0..count)
        .map(|i| (i as f64 * width, (i + 1) as f64 * width))
        .collect()
}

/// A full wavelet packet tree down to `max_level`, as `pywt.WaveletPacket(x, wavelet, mode)`.
#[derive(Debug, Clone, PartialEq)]
pub struct WaveletPacket {
    wavelet: Wavelet,
    mode: Mode,
    max_level: usize,
    len: usize,
    /// levels[k][i]: coefficients of the node with natural index i at level k (levels[0][0] = x).
    levels: Vec<Vec<Vec<f64>>>,
}

impl WaveletPacket {
    /// Decompose `x` (any unit) into all packet nodes of levels 1..=`max_level`.
    ///
    /// # Errors
    /// [`Error::TooShort`] for an empty `x`; [`Error::NonFinite`]; [`Error::LevelTooDeep`] when
    /// `max_level` exceeds [`dwt_max_level`] for this length and wavelet (PyWavelets' default
    /// `maxlevel`).
    pub fn new(x: &[f64], wavelet: Wavelet, mode: Mode, max_level: usize) -> Result<Self> {
        validate::min_len(x, 1, "signal for WaveletPacket")?;
        validate::finite(x, "signal for WaveletPacket")?;
        let deepest = dwt_max_level(x.len(), wavelet.dec_len());
        if max_level > deepest {
            return Err(Error::LevelTooDeep {
                level: max_level,
                max_level: deepest,
                len: x.len(),
            });
        }
        let hi = wavelet.dec_hi();
        let lo = wavelet.dec_lo();
        let mut levels: Vec<Vec<Vec<f64>>> = vec![vec![x.to_vec()]];
        for _ in 0..max_level {
            let next = levels
                .last()
                .map(|parents| {
                    parents
                        .iter()
                        .flat_map(|p| [convolve_down(p, lo, mode), convolve_down(p, &hi, mode)])
                        .collect()
                })
                .unwrap_or_default();
            levels.push(next);
        }
        Ok(Self {
            wavelet,
            mode,
            max_level,
            len: x.len(),
            levels,
        })
    }

    /// Deepest level decomposed.
    pub fn max_level(&self) -> usize {
        self.max_level
    }

    /// Wavelet used.
    pub fn wavelet(&self) -> Wavelet {
        self.wavelet
    }

    /// Extension mode used.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Length of the decomposed signal in samples.
    pub fn signal_len(&self) -> usize {
        self.len
    }

    /// Nodes of `level` in `order` (`pywt.WaveletPacket.get_level(level, order)`); level 0 is the signal.
    ///
    /// # Errors
    /// [`Error::LevelTooDeep`] when `level > self.max_level()`.
    pub fn get_level(&self, level: usize, order: Order) -> Result<Vec<Node>> {
        let nodes = self.level(level)?;
        Ok(natural_indices(level, order)
            .into_iter()
            .filter_map(|i| {
                nodes.get(i).map(|c| Node {
                    path: path_of(i, level),
                    coefficients: c.clone(),
                })
            })
            .collect())
    }

    /// Energies Σ c² (signal unit²) of the nodes of `level` in `order`.
    ///
    /// # Errors
    /// [`Error::LevelTooDeep`] when `level > self.max_level()`.
    pub fn energies(&self, level: usize, order: Order) -> Result<Vec<f64>> {
        let nodes = self.level(level)?;
        Ok(natural_indices(level, order)
            .into_iter()
            .filter_map(|i| nodes.get(i).map(|c| c.iter().map(|v| v * v).sum()))
            .collect())
    }

    /// Node energies of `level` in `order` as fractions of the level's total (dimensionless, sum 1).
    ///
    /// # Errors
    /// [`Error::LevelTooDeep`] when `level > self.max_level()`; [`Error::ZeroTotal`] for an all-zero signal.
    pub fn energy_fractions(&self, level: usize, order: Order) -> Result<Vec<f64>> {
        let energies = self.energies(level, order)?;
        let total: f64 = energies.iter().sum();
        if total <= 0.0 {
            return Err(Error::ZeroTotal {
                what: format!("wavelet packet energy fractions at level {level}"),
            });
        }
        Ok(energies.into_iter().map(|e| e / total).collect())
    }

    /// Coefficients of all nodes of `level`, natural order.
    fn level(&self, level: usize) -> Result<&Vec<Vec<f64>>> {
        self.levels.get(level).ok_or(Error::LevelTooDeep {
            level,
            max_level: self.max_level,
            len: self.len,
        })
    }
}

/// Natural indices of the nodes of `level`, listed in `order`.
fn natural_indices(level: usize, order: Order) -> Vec<usize> {
    let count = 1usize << level;
    match order {
        Order::Natural => (0..count).collect(),
        Order::Frequency => (0..count).map(gray).collect(),
    }
}
