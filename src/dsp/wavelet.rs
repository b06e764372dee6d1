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
//! - [`packet_energies`], [`packet_energy_fractions`]: the node energies of one packet level,
//!   bit for bit those of [`WaveletPacket`], without keeping the tree;
//! - [`dwt_max_level`]: `pywt.dwt_max_level(len, dec_len)`.

use crate::error::DspError;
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
            .ok_or_else(|| {
                Error::Dsp(DspError::UnsupportedWavelet {
                    name: name.to_string(),
                    allowed: ALLOWED.to_string(),
                })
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
/// [`Error::TooShort`] for an empty `x`; [`DspError::NonFinite`].
pub fn dwt(x: &[f64], wavelet: Wavelet, mode: Mode) -> Result<Dwt> {
    validate::min_len(x, 1, "signal for dwt")?;
    validate::finite(x, "signal for dwt")?;
    let bank = FilterBank::new(wavelet, mode);
    let out_len = bank.out_len(x.len());
    let mut approx = vec![0.0; out_len];
    let mut detail = vec![0.0; out_len];
    bank.split(x, &mut approx, &mut detail);
    Ok(Dwt { approx, detail })
}

/// Outputs computed together by [`FilterBank`]: BLOCK accumulators per filter, i.e. BLOCK/2
/// SSE2 registers each, which stay in registers while the taps stream past.
const BLOCK: usize = 8;

/// Samples of x̃ one block reads, 2·(HALF − 1 + BLOCK), at most (db10, HALF = 10).
const STRETCH_MAX: usize = 2 * (BLOCK + 9);

/// PyWavelets' downsampling convolution of a non-empty signal with `dec_lo` and `dec_hi` at once.
///
/// Output o of filter h is Σ_j h[j]·x̃[s + 2o − j], j ascending as in PyWavelets (so the values
/// are those of the one-sum-at-a-time definition, bit for bit), where x̃ is the extended signal
/// and s = 1 (symmetric) or ⌊L/2⌋ (periodization). Outputs are computed BLOCK at a time, low-pass
/// and high-pass in the same pass over the block's stretch of x̃, tap by tap over the even and odd
/// samples ([`block_products`]). Blocks at the edges first copy their stretch through the
/// extension rule; all others read it from `x` in place.
struct FilterBank {
    wavelet: Wavelet,
    mode: Mode,
    /// PyWavelets `dec_lo`, taps in PyWavelets' order.
    lo: &'static [f64],
    /// PyWavelets `dec_hi`.
    hi: Vec<f64>,
}

/// Receives the outputs of both filters: full blocks o..o + BLOCK, then the last o..o + len.
trait BlockSink {
    fn full(&mut self, o: usize, lo: &[f64; BLOCK], hi: &[f64; BLOCK]);
    fn tail(&mut self, o: usize, lo: &[f64], hi: &[f64]);
}

/// Stores the outputs.
struct Store<'a> {
    lo: &'a mut [f64],
    hi: &'a mut [f64],
}

impl BlockSink for Store<'_> {
    #[inline(always)]
    fn full(&mut self, o: usize, lo: &[f64; BLOCK], hi: &[f64; BLOCK]) {
        self.lo[o..o + BLOCK].copy_from_slice(lo);
        self.hi[o..o + BLOCK].copy_from_slice(hi);
    }

    fn tail(&mut self, o: usize, lo: &[f64], hi: &[f64]) {
        self.lo[o..o + lo.len()].copy_from_slice(lo);
        self.hi[o..o + hi.len()].copy_from_slice(hi);
    }
}

/// Sums the squares of the outputs in output order (as `iter().map(|v| v * v).sum()`).
struct Energies {
    lo: f64,
    hi: f64,
}

impl BlockSink for Energies {
    #[inline(always)]
    fn full(&mut self, _: usize, lo: &[f64; BLOCK], hi: &[f64; BLOCK]) {
        for (l, h) in lo.iter().zip(hi) {
            self.lo += l * l;
            self.hi += h * h;
        }
    }

    fn tail(&mut self, _: usize, lo: &[f64], hi: &[f64]) {
        for (l, h) in lo.iter().zip(hi) {
            self.lo += l * l;
            self.hi += h * h;
        }
    }
}

impl FilterBank {
    fn new(wavelet: Wavelet, mode: Mode) -> Self {
        Self {
            wavelet,
            mode,
            lo: wavelet.dec_lo(),
            hi: wavelet.dec_hi(),
        }
    }

    /// Coefficients per band for an `n`-sample input.
    fn out_len(&self, n: usize) -> usize {
        dwt_coeff_len(n, self.lo.len(), self.mode)
    }

    /// Approximation and detail coefficients of a non-empty `x` into `lo` and `hi` (each exactly
    /// [`Self::out_len`] long).
    fn split(&self, x: &[f64], lo: &mut [f64], hi: &mut [f64]) {
        self.run(x, &mut Store { lo, hi });
    }

    /// Energies Σ c² (signal unit²) of the approximation and detail coefficients of a non-empty
    /// `x`, summed in coefficient order without storing them.
    fn split_energies(&self, x: &[f64]) -> (f64, f64) {
        let mut e = Energies { lo: -0.0, hi: -0.0 };
        self.run(x, &mut e);
        (e.lo, e.hi)
    }

    /// Runs the kernel for this filter length.
    fn run(&self, x: &[f64], sink: &mut impl BlockSink) {
        match self.wavelet {
            Wavelet::Db1 => kernel::<1>(self, x, sink),
            Wavelet::Db2 => kernel::<2>(self, x, sink),
            Wavelet::Db3 => kernel::<3>(self, x, sink),
            Wavelet::Db4 => kernel::<4>(self, x, sink),
            Wavelet::Db5 => kernel::<5>(self, x, sink),
            Wavelet::Db6 => kernel::<6>(self, x, sink),
            Wavelet::Db7 => kernel::<7>(self, x, sink),
            Wavelet::Db8 => kernel::<8>(self, x, sink),
            Wavelet::Db9 => kernel::<9>(self, x, sink),
            Wavelet::Db10 => kernel::<10>(self, x, sink),
        }
    }

    /// x̃[m] of a non-empty `x`, for any m.
    fn extended(&self, x: &[f64], m: isize) -> f64 {
        let n = x.len();
        match self.mode {
            Mode::Symmetric => {
                // x̃ has period 2N: x̃[m] = x[r] for r = m mod 2N < N, else x[2N − 1 − r].
                let r = m.rem_euclid(2 * n as isize) as usize;
                if r < n { x[r] } else { x[2 * n - 1 - r] }
            }
            Mode::Periodization => {
                // Odd N: append x[N−1]; then periodic with the even period.
                let r = m.rem_euclid((n + n % 2) as isize) as usize;
                if r < n { x[r] } else { x[n - 1] }
            }
        }
    }
}

/// The filter pair of `bank` as [taps 2k, taps 2k + 1] of each filter, k < HALF.
fn tap_pairs<const HALF: usize>(bank: &FilterBank) -> ([[f64; 2]; HALF], [[f64; 2]; HALF]) {
    assert!(
        bank.lo.len() == 2 * HALF
            && bank.hi.len() == 2 * HALF
            && 2 * (HALF - 1 + BLOCK) <= STRETCH_MAX,
        "a 2·HALF-tap filter pair, HALF ≤ 10"
    );
    let mut lo = [[0.0_f64; 2]; HALF];
    let mut hi = [[0.0_f64; 2]; HALF];
    for (k, (l, h)) in lo.iter_mut().zip(&mut hi).enumerate() {
        *l = [bank.lo[2 * k], bank.lo[2 * k + 1]];
        *h = [bank.hi[2 * k], bank.hi[2 * k + 1]];
    }
    (lo, hi)
}

/// The outputs of both `2·HALF`-tap filters of `bank` for a non-empty `x`, BLOCK at a time (see
/// [`block`]).
#[inline(always)]
fn kernel<const HALF: usize>(bank: &FilterBank, x: &[f64], sink: &mut impl BlockSink) {
    let (lo, hi) = tap_pairs::<HALF>(bank);
    let s = match bank.mode {
        Mode::Symmetric => 1,
        Mode::Periodization => HALF,
    };
    let base = s as isize - (2 * HALF as isize - 1);
    let out_len = bank.out_len(x.len());
    let full = out_len / BLOCK * BLOCK;
    for o in (0..full).step_by(BLOCK) {
        let (l, h) = block(bank, x, base + 2 * o as isize, &lo, &hi);
        sink.full(o, &l, &h);
    }
    if full < out_len {
        let (l, h) = block(bank, x, base + 2 * full as isize, &lo, &hi);
        sink.tail(full, &l[..out_len - full], &h[..out_len - full]);
    }
}

/// One block of outputs o..o + BLOCK of both filters; `start` = base + 2o with
/// base = s − (2·HALF − 1), `lo[k]`/`hi[k]` = taps [2k, 2k + 1].
///
/// The block reads the stretch x̃[start..][..2·(HALF − 1 + BLOCK)]: straight from `x` inside it,
/// else from a copy extended by the mode's rule (see [`block_products`]).
#[inline(always)]
fn block<const HALF: usize>(
    bank: &FilterBank,
    x: &[f64],
    start: isize,
    lo: &[[f64; 2]; HALF],
    hi: &[[f64; 2]; HALF],
) -> ([f64; BLOCK], [f64; BLOCK]) {
    let len = 2 * (HALF - 1 + BLOCK);
    let extended: [f64; STRETCH_MAX];
    let stretch = match usize::try_from(start).ok().and_then(|i| x.get(i..i + len)) {
        Some(inside) => inside,
        None => {
            extended = std::array::from_fn(|m| bank.extended(x, start + m as isize));
            &extended[..]
        }
    };
    block_products(stretch, lo, hi)
}

/// Outputs t < BLOCK of both filters from `stretch` (at least 2·(HALF − 1 + BLOCK) samples of
/// x̃ from the block's start), each summed over j ascending from −0.0.
///
/// Output t gets taps 2k and 2k + 1 from stretch[2(r + t) + 1] and stretch[2(r + t)],
/// r = HALF − 1 − k: the odd and even samples (polyphase), so that each tap's products for the
/// block are a few SSE2 multiply-adds, low-pass and high-pass sharing the loads. The phases are
/// read from the stretch in place rather than copied out first, which would make those reads wait
/// on just-stored, misaligned data (failed store-to-load forwarding). HALF is a constant so that
/// the tap loop unrolls and the indexing needs no bounds checks.
#[inline(always)]
fn block_products<const HALF: usize>(
    stretch: &[f64],
    lo: &[[f64; 2]; HALF],
    hi: &[[f64; 2]; HALF],
) -> ([f64; BLOCK], [f64; BLOCK]) {
    let stretch = &stretch[..2 * (HALF - 1 + BLOCK)];
    let mut acc_lo = [-0.0_f64; BLOCK];
    let mut acc_hi = [-0.0_f64; BLOCK];
    for k in 0..HALF {
        let r = HALF - 1 - k;
        for t in 0..BLOCK {
            let v = stretch[2 * (r + t) + 1];
            acc_lo[t] += lo[k][0] * v;
            acc_hi[t] += hi[k][0] * v;
        }
        for t in 0..BLOCK {
            let v = stretch[2 * (r + t)];
            acc_lo[t] += lo[k][1] * v;
            acc_hi[t] += hi[k][1] * v;
        }
    }
    (acc_lo, acc_hi)
}

/// Outputs 0..`outputs` of both filters when every sample they read is in `parent`, which starts
/// where output 0's stretch does and holds at least 2·⌈outputs⌉ + 2·HALF − 2 samples, ⌈·⌉
/// rounding up to a multiple of BLOCK.
#[inline(always)]
fn filter_inside<const HALF: usize>(
    parent: &[f64],
    outputs: usize,
    lo: &[[f64; 2]; HALF],
    hi: &[[f64; 2]; HALF],
    sink: &mut impl BlockSink,
) {
    let full = outputs / BLOCK * BLOCK;
    for o in (0..full).step_by(BLOCK) {
        let (l, h) = block_products(&parent[2 * o..], lo, hi);
        sink.full(o, &l, &h);
    }
    if full < outputs {
        let (l, h) = block_products(&parent[2 * full..], lo, hi);
        sink.tail(full, &l[..outputs - full], &h[..outputs - full]);
    }
}

/// Samples of the whole tree per chunk of [`periodic_energies`]: leaves × outputs per leaf, so
/// that each level's chunk buffers (≈ this many samples, 32 KiB) stay in the L1 cache.
const CHUNK_SAMPLES: usize = 4096;

/// Outputs per leaf per chunk of [`periodic_energies`] for a `2·HALF`-tap filter at `level`, when
/// streaming pays: the leaves are at least a chunk long, and the samples each chunk recomputes
/// (the filter's reach, about 2·HALF + 6 per node and level, compounded down the tree) stay
/// within about an eighth of the chunk. None otherwise (deep levels of long filters, short
/// signals).
fn periodic_chunk(half: usize, level: usize, n: usize) -> Option<usize> {
    let reach = (2 * half + 6).checked_mul(1_usize.checked_shl(u32::try_from(level).ok()?)?)?;
    // reach ≤ CHUNK_SAMPLES / 8 keeps the chunk at 64 outputs or more.
    let chunk = (CHUNK_SAMPLES >> level).next_multiple_of(BLOCK);
    (reach <= CHUNK_SAMPLES / 8 && n >> level >= chunk).then_some(chunk)
}

/// Leaf energies (natural order) of the packet tree of `level` ≥ 1 under periodization when
/// 2^level divides N, `chunk` outputs per leaf at a time ([`periodic_chunk`]). Then no level pads
/// an odd length, and every node read periodically is the periodic extension of the same sums
/// (node k at index i + N/2^k equals node k at i, bit for bit), so the tree can be streamed.
///
/// The leaves are computed a chunk of outputs at a time; each level computes, for every node,
/// just the stretch its children's chunk reads (the chunk plus the filter's reach, so a few
/// samples per chunk are computed twice). No buffer exceeds a few chunks, all stay in cache,
/// and the squares are summed in output order as in [`WaveletPacket::energies`].
fn periodic_energies<const HALF: usize>(
    x: &[f64],
    bank: &FilterBank,
    level: usize,
    chunk: usize,
) -> Vec<f64> {
    let (lo, hi) = tap_pairs::<HALF>(bank);
    let n = x.len();
    let leaf_len = n >> level;
    // base = s − (2·HALF − 1) with s = HALF: output o of a node starts reading its parent at
    // 2o + base.
    let base = 1 - HALF as isize;
    // computed[k] outputs per node of level k per chunk (whole blocks), reading
    // needed[k − 1] = 2·computed[k] + 2·HALF − 2 samples of its parent.
    let mut computed = vec![chunk; level + 1];
    let mut needed = vec![chunk; level + 1];
    for k in (1..=level).rev() {
        computed[k] = needed[k].next_multiple_of(BLOCK);
        needed[k - 1] = 2 * computed[k] + 2 * HALF - 2;
    }
    // bufs[k]: the 2^k nodes of level k (1 ≤ k < level), node i at [i·computed[k], …).
    let mut bufs: Vec<Vec<f64>> = (0..level)
        .map(|k| match k {
            0 => Vec::new(),
            _ => vec![0.0; computed[k] << k],
        })
        .collect();
    let mut wrapped = vec![0.0; needed[0]];
    let mut energies = vec![-0.0_f64; 1 << level];
    let mut starts = vec![0_isize; level + 1];
    for a in (0..leaf_len).step_by(chunk) {
        // starts[k]: index in node k of the first sample of this chunk's stretch.
        starts[level] = a as isize;
        for k in (1..=level).rev() {
            starts[k - 1] = 2 * starts[k] + base;
        }
        let root: &[f64] = match usize::try_from(starts[0])
            .ok()
            .and_then(|i| x.get(i..i + needed[0]))
        {
            Some(inside) => inside,
            None => {
                for (m, v) in wrapped.iter_mut().enumerate() {
                    *v = x[(starts[0] + m as isize).rem_euclid(n as isize) as usize];
                }
                &wrapped
            }
        };
        for k in 1..level {
            let (done, rest) = bufs.split_at_mut(k);
            let parents: &[f64] = if k == 1 { root } else { &done[k - 1] };
            let stride = if k == 1 { needed[0] } else { computed[k - 1] };
            let width = computed[k];
            for (p, kids) in parents
                .chunks_exact(stride)
                .zip(rest[0].chunks_exact_mut(2 * width))
            {
                let (l, h) = kids.split_at_mut(width);
                filter_inside(p, width, &lo, &hi, &mut Store { lo: l, hi: h });
            }
        }
        let parents: &[f64] = if level == 1 { root } else { &bufs[level - 1] };
        let stride = if level == 1 {
            needed[0]
        } else {
            computed[level - 1]
        };
        let valid = chunk.min(leaf_len - a);
        for (p, e) in parents
            .chunks_exact(stride)
            .zip(energies.chunks_exact_mut(2))
        {
            let mut sums = Energies { lo: e[0], hi: e[1] };
            filter_inside(p, valid, &lo, &hi, &mut sums);
            e.copy_from_slice(&[sums.lo, sums.hi]);
        }
    }
    energies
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
    /// [`Error::TooShort`] for an empty `x`; [`DspError::NonFinite`]; [`DspError::LevelTooDeep`] when
    /// `max_level` exceeds [`dwt_max_level`] for this length and wavelet (PyWavelets' default
    /// `maxlevel`).
    pub fn new(x: &[f64], wavelet: Wavelet, mode: Mode, max_level: usize) -> Result<Self> {
        validate::min_len(x, 1, "signal for WaveletPacket")?;
        validate::finite(x, "signal for WaveletPacket")?;
        let deepest = dwt_max_level(x.len(), wavelet.dec_len());
        if max_level > deepest {
            return Err(Error::Dsp(DspError::LevelTooDeep {
                level: max_level,
                max_level: deepest,
                len: x.len(),
            }));
        }
        let bank = FilterBank::new(wavelet, mode);
        let mut levels: Vec<Vec<Vec<f64>>> = vec![vec![x.to_vec()]];
        for _ in 0..max_level {
            let next = levels
                .last()
                .map(|parents| {
                    parents
                        .iter()
                        .flat_map(|p| {
                            let mut lo = vec![0.0; bank.out_len(p.len())];
                            let mut hi = lo.clone();
                            bank.split(p, &mut lo, &mut hi);
                            [lo, hi]
                        })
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
    /// [`DspError::LevelTooDeep`] when `level > self.max_level()`.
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
    /// [`DspError::LevelTooDeep`] when `level > self.max_level()`.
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
    /// [`DspError::LevelTooDeep`] when `level > self.max_level()`; [`DspError::ZeroTotal`] for an all-zero signal.
    pub fn energy_fractions(&self, level: usize, order: Order) -> Result<Vec<f64>> {
        let energies = self.energies(level, order)?;
        let total: f64 = energies.iter().sum();
        if total <= 0.0 {
            return Err(Error::Dsp(DspError::ZeroTotal {
                what: format!("wavelet packet energy fractions at level {level}"),
            }));
        }
        Ok(energies.into_iter().map(|e| e / total).collect())
    }

    /// Coefficients of all nodes of `level`, natural order.
    fn level(&self, level: usize) -> Result<&Vec<Vec<f64>>> {
        self.levels
            .get(level)
            .ok_or(Error::Dsp(DspError::LevelTooDeep {
                level,
                max_level: self.max_level,
                len: self.len,
            }))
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

/// Energies Σ c² (signal unit²) of the `2^level` packet nodes of `level` in `order`, exactly
/// `WaveletPacket::new(x, wavelet, mode, level)?.energies(level, order)` (same sums in the same
/// order, so the same bits) without keeping the tree: the last level's coefficients are summed as
/// they are computed. Under [`Mode::Periodization`] with N a multiple of 2^level (the feature
/// pipeline's case) the tree is streamed in cache-sized chunks, with no buffer of signal size;
/// otherwise it is walked depth first with one pair of node buffers per intermediate level.
///
/// # Errors
/// As [`WaveletPacket::new`]: [`Error::TooShort`] for an empty `x`; [`DspError::NonFinite`];
/// [`DspError::LevelTooDeep`] when `level` exceeds [`dwt_max_level`] for this length and wavelet.
pub fn packet_energies(
    x: &[f64],
    wavelet: Wavelet,
    mode: Mode,
    level: usize,
    order: Order,
) -> Result<Vec<f64>> {
    validate::finite(x, "signal for WaveletPacket")?;
    packet_energies_finite(x, wavelet, mode, level, order)
}

/// [`packet_energies`] of a signal the caller has checked finite.
fn packet_energies_finite(
    x: &[f64],
    wavelet: Wavelet,
    mode: Mode,
    level: usize,
    order: Order,
) -> Result<Vec<f64>> {
    validate::min_len(x, 1, "signal for WaveletPacket")?;
    let deepest = dwt_max_level(x.len(), wavelet.dec_len());
    if level > deepest {
        return Err(Error::Dsp(DspError::LevelTooDeep {
            level,
            max_level: deepest,
            len: x.len(),
        }));
    }
    let natural = match level {
        0 => vec![x.iter().map(|v| v * v).sum()],
        _ => natural_energies(x, &FilterBank::new(wavelet, mode), level),
    };
    Ok(natural_indices(level, order)
        .into_iter()
        .map(|i| natural[i])
        .collect())
}

/// Node energies of `level` in `order` as fractions of the level's total (dimensionless, sum 1),
/// exactly `WaveletPacket::new(x, wavelet, mode, level)?.energy_fractions(level, order)`; see
/// [`packet_energies`].
///
/// # Errors
/// As [`packet_energies`]; [`DspError::ZeroTotal`] for an all-zero signal.
pub fn packet_energy_fractions(
    x: &[f64],
    wavelet: Wavelet,
    mode: Mode,
    level: usize,
    order: Order,
) -> Result<Vec<f64>> {
    validate::finite(x, "signal for WaveletPacket")?;
    packet_energy_fractions_finite(x, wavelet, mode, level, order)
}

/// [`packet_energy_fractions`] of a signal the caller has checked finite (an analysed channel).
pub(crate) fn packet_energy_fractions_finite(
    x: &[f64],
    wavelet: Wavelet,
    mode: Mode,
    level: usize,
    order: Order,
) -> Result<Vec<f64>> {
    let energies = packet_energies_finite(x, wavelet, mode, level, order)?;
    let total: f64 = energies.iter().sum();
    if total <= 0.0 {
        return Err(Error::Dsp(DspError::ZeroTotal {
            what: format!("wavelet packet energy fractions at level {level}"),
        }));
    }
    Ok(energies.into_iter().map(|e| e / total).collect())
}

/// Energies of the nodes of `level` ≥ 1 of a non-empty `x`, natural order.
fn natural_energies(x: &[f64], bank: &FilterBank, level: usize) -> Vec<f64> {
    let periodic = bank.mode == Mode::Periodization && x.len() % (1 << level) == 0;
    if let Some(chunk) = periodic_chunk(bank.lo.len() / 2, level, x.len()).filter(|_| periodic) {
        return match bank.wavelet {
            Wavelet::Db1 => periodic_energies::<1>(x, bank, level, chunk),
            Wavelet::Db2 => periodic_energies::<2>(x, bank, level, chunk),
            Wavelet::Db3 => periodic_energies::<3>(x, bank, level, chunk),
            Wavelet::Db4 => periodic_energies::<4>(x, bank, level, chunk),
            Wavelet::Db5 => periodic_energies::<5>(x, bank, level, chunk),
            Wavelet::Db6 => periodic_energies::<6>(x, bank, level, chunk),
            Wavelet::Db7 => periodic_energies::<7>(x, bank, level, chunk),
            Wavelet::Db8 => periodic_energies::<8>(x, bank, level, chunk),
            Wavelet::Db9 => periodic_energies::<9>(x, bank, level, chunk),
            Wavelet::Db10 => periodic_energies::<10>(x, bank, level, chunk),
        };
    }
    // Depth first, a before d (so natural order): one (a, d) buffer pair per intermediate depth,
    // reused by every node at that depth; the last level is only summed.
    let mut pairs = Vec::with_capacity(level - 1);
    let mut len = x.len();
    for _ in 1..level {
        len = bank.out_len(len);
        pairs.push((vec![0.0; len], vec![0.0; len]));
    }
    let mut energies = Vec::with_capacity(1 << level);
    descend(x, bank, &mut pairs, &mut energies);
    energies
}

/// Appends to `energies` the energies of the leaves below `node`, natural order; `pairs` holds
/// the children's buffers of each depth below it.
fn descend(
    node: &[f64],
    bank: &FilterBank,
    pairs: &mut [(Vec<f64>, Vec<f64>)],
    energies: &mut Vec<f64>,
) {
    match pairs.split_first_mut() {
        None => {
            let (lo, hi) = bank.split_energies(node);
            energies.extend([lo, hi]);
        }
        Some(((lo, hi), deeper)) => {
            bank.split(node, lo, hi);
            descend(lo, bank, deeper, energies);
            descend(hi, bank, deeper, energies);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seeded uniform samples in [−1, 1) (64-bit LCG, 53 high bits).
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                2.0 * ((state >> 11) as f64 / (1u64 << 53) as f64) - 1.0
            })
            .collect()
    }

    /// The definition, one output at a time: Σ_j h[j]·x̃[s + 2o − j], j ascending from −0.0.
    fn convolve_down_by_definition(x: &[f64], h: &[f64], mode: Mode) -> Vec<f64> {
        let n = x.len();
        let s = match mode {
            Mode::Symmetric => 1,
            Mode::Periodization => h.len() / 2,
        };
        let extended = |m: isize| match mode {
            Mode::Symmetric => {
                let r = m.rem_euclid(2 * n as isize) as usize;
                if r < n { x[r] } else { x[2 * n - 1 - r] }
            }
            Mode::Periodization => {
                let r = m.rem_euclid((n + n % 2) as isize) as usize;
                if r < n { x[r] } else { x[n - 1] }
            }
        };
        (0..dwt_coeff_len(n, h.len(), mode))
            .map(|o| {
                let i = (s + 2 * o) as isize;
                let mut acc = -0.0_f64;
                for (j, hj) in h.iter().enumerate() {
                    acc += hj * extended(i - j as isize);
                }
                acc
            })
            .collect()
    }

    fn lengths() -> impl Iterator<Item = usize> {
        (1..=90).chain([
            127, 128, 255, 256, 257, 1000, 1001, 4099, 4096, 24_000, 24_576, 100_000,
        ])
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|c| c.to_bits()).collect()
    }

    #[test]
    fn filter_bank_equals_the_one_sum_at_a_time_definition_bit_for_bit() {
        for wavelet in Wavelet::ALL {
            for mode in [Mode::Periodization, Mode::Symmetric] {
                let bank = FilterBank::new(wavelet, mode);
                for n in lengths() {
                    let x = noise(n, n as u64);
                    let out_len = bank.out_len(n);
                    let (mut lo, mut hi) = (vec![f64::NAN; out_len], vec![f64::NAN; out_len]);
                    bank.split(&x, &mut lo, &mut hi);
                    let want_lo = convolve_down_by_definition(&x, wavelet.dec_lo(), mode);
                    let want_hi = convolve_down_by_definition(&x, &wavelet.dec_hi(), mode);
                    assert_eq!(bits(&lo), bits(&want_lo), "{wavelet} {mode:?} N={n} lo");
                    assert_eq!(bits(&hi), bits(&want_hi), "{wavelet} {mode:?} N={n} hi");
                    let (e_lo, e_hi) = bank.split_energies(&x);
                    let sq = |v: &[f64]| v.iter().map(|c| c * c).sum::<f64>();
                    assert_eq!(
                        e_lo.to_bits(),
                        sq(&want_lo).to_bits(),
                        "{wavelet} {mode:?} N={n}"
                    );
                    assert_eq!(
                        e_hi.to_bits(),
                        sq(&want_hi).to_bits(),
                        "{wavelet} {mode:?} N={n}"
                    );
                }
            }
        }
    }

    #[test]
    fn packet_energies_equal_a_tree_of_definition_convolutions_bit_for_bit() -> Result<()> {
        for wavelet in Wavelet::ALL {
            for mode in [Mode::Periodization, Mode::Symmetric] {
                for n in lengths().filter(|n| n % 7 == 0 || *n > 90) {
                    let x = noise(n, 3 * n as u64 + 1);
                    let deepest = dwt_max_level(n, wavelet.dec_len()).min(5);
                    let mut nodes = vec![x.clone()];
                    for level in 1..=deepest {
                        nodes = nodes
                            .iter()
                            .flat_map(|p| {
                                [
                                    convolve_down_by_definition(p, wavelet.dec_lo(), mode),
                                    convolve_down_by_definition(p, &wavelet.dec_hi(), mode),
                                ]
                            })
                            .collect();
                        let want: Vec<f64> = nodes
                            .iter()
                            .map(|c| c.iter().map(|v| v * v).sum())
                            .collect();
                        let got = packet_energies(&x, wavelet, mode, level, Order::Natural)?;
                        assert_eq!(bits(&got), bits(&want), "{wavelet} {mode:?} N={n} L{level}");
                    }
                }
            }
        }
        Ok(())
    }
}
