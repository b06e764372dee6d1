//! One [`Features`] value per recording and per block: the operating point and, per channel, the
//! vibration indicators that the diagnosis compares; plus the block-wise driver
//! [`analyze_blocks`] that reads a recording of any length through a [`RecordingReader`].
//!
//! ## Conventions (stated once for every feature here)
//! - **Speed** is the pinion (input) shaft speed in rpm. With a tacho channel it comes from the
//!   pulse times ([`crate::dsp::tacho::analyze_tacho`]; a tacho on the gear shaft is converted with
//!   Z2/Z1). Without one it is estimated per block from the vibration peak near the mesh order of
//!   the first accelerometer (or the first non-tacho channel) around the given hint, ±10 %
//!   ([`crate::dsp::tacho::estimate_speed_from_vibration`]), and flagged `speed_estimated: true`;
//!   if no peak is found the hint itself is used (`speed_source.kind = "given"`, still estimated).
//!   With an estimated speed the shaft is taken as turning at constant speed within the block.
//! - **Torque** is the first channel of kind `torque` (N·m). Its regime is read from a smoothed
//!   track (means over [`RegimeOptions::smoothing_s`] = 50 ms frames): `drive` for T > +d, `coast`
//!   for T < −d, `float` for |T| ≤ d, with the deadband d = max(5 % of the largest |smoothed T|
//!   of the whole recording, 1 N·m). A block's `regime` is the regime that holds the largest share
//!   of its frames; runs shorter than 0.5 s are merged into the run before them.
//! - **Orders** are relative to the pinion; mesh order = Z1; gear order = Z1/Z2. Channels are
//!   resampled to equal pinion angles ([`crate::dsp::order::angular_resample`], at least
//!   64 samples/rev and never coarser than the time grid); the order spectrum, its amplitudes and
//!   the envelope use the largest 5-smooth number of whole revolutions of the block (≥ 90 % of
//!   them from 100 revolutions on; fast FFT lengths), the TSA all of them; order amplitudes are one-sided, peak
//!   (a sine of amplitude A reads A), Hann. An order above 0.45·fs at the block's top speed is
//!   `above_nyquist` (never a number). `amplitude_over_rms` divides by the AC RMS (standard
//!   deviation, population) of the channel; it is `null` when that RMS is zero.
//! - **Statistics** ([`Stats`]) are population moments of the raw channel (two passes per cached
//!   chunk of 2048 samples, chunks merged — Pébay 2008); kurtosis is Pearson (normal = 3); `null`
//!   where undefined (zero variance, zero RMS).
//! - **Envelope**: the angle signal band-passed to orders Z1 ± max(Z1/2, 2.5) (clipped to the
//!   measurable range), Hilbert envelope (evaluated at 64 samples/rev when the angle grid is finer:
//!   exact samples of the analytic signal, see [`ENVELOPE_SAMPLES_PER_REV`]), Hann amplitude
//!   spectrum of the mean-removed envelope; the feature is its amplitude at pinion order 1
//!   (channel unit).
//! - **Gear metrics** (FM0, FM4, M6A, M8A, ER, SLF) come from the TSA of the whole block on the
//!   pinion shaft ([`crate::dsp::tsa`]), mesh order Z1, in `gear`; and, when Z2 is known, from the
//!   TSA on the gear shaft ([`crate::dsp::tsa_gear`], interpolated from the same pinion-angle
//!   signal), mesh order Z2, in `gear_shaft` (`None` without Z2 or with fewer than 2 complete gear
//!   revolutions in the block). NA4 of block k is the kurtosis of block k's residual normalized by
//!   the mean residual variance of blocks 0..=k (the run's trend, Lebold et al.), on each shaft.
//! - **Wavelet packets**: `db4`, level 3, periodization, frequency order, on the mean-removed
//!   channel; energies as fractions of the total, band i covering [i, i+1]·fs/16 Hz.
//!   `null` for an all-zero (after mean removal) channel.
//! - **Spectrum** (for `spectrum.csv` and plots): one-sided amplitude, Hann, the linear mean of the
//!   amplitude spectra of 50 %-overlapping frames of [`spectrum_frame_len`] samples.
//! - **Aggregate** features of several blocks: statistics are exact over all samples (each read
//!   once, merged moments); speed min/max over all blocks and mean weighted by block duration;
//!   order amplitudes, envelope, gear metrics and wavelet fractions are the means of the block
//!   values (an order is `above_nyquist` if it is in any block); NA4 is the last block's value.
//!   Gear-shaft metrics are means over the blocks that have them.
//!
//! Division by an RMS, a variance or a total is always guarded: the result is `None`, never NaN.

use std::path::PathBuf;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dsp::envelope::{Band, band_envelope_strided};
use crate::dsp::order::{
    AngleGrid, AngleSignal, OrderSet, OrderSpectrum, OrderValue, ShaftAngle,
    hann_order_spectrum_from_fft, min_samples_per_rev, order_amplitudes, real_fft_owned,
};
use crate::dsp::spectrum::{Detrend, SpectrumAnalyzer, SpectrumOptions, amplitude_at};
use crate::dsp::stats::Stats;
use crate::dsp::tacho::{TachoOptions, analyze_tacho, estimate_speed_from_vibration};
use crate::dsp::tsa::{GearMetricsOptions, gear_metrics, gear_signals, na4, tsa_from_angle};
use crate::dsp::tsa_gear::{GearTeeth, tsa_gear_shaft};
use crate::dsp::validate;
use crate::dsp::wavelet::{Mode, Order, Wavelet, band_edges_hz, packet_energy_fractions_finite};
use crate::dsp::window::Window;
use crate::error::{Error, Result};
use crate::ingest::{ChannelKind, ChannelSpec, Recording, RecordingReader, Shaft};

/// Wavelet of the packet energies.
pub const WAVELET: Wavelet = Wavelet::Db4;
/// Level of the packet energies (2³ = 8 bands).
pub const WAVELET_LEVEL: usize = 3;
/// Fewest samples per pinion revolution of the angle grid.
pub const MIN_SAMPLES_PER_REV: usize = 64;
/// Relative half-width of the speed search band when the speed is estimated from vibration.
pub const SPEED_SEARCH_FRACTION: f64 = 0.1;

/// Gear-pair kinematics for order analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Kinematics {
    /// Pinion teeth Z1 (the mesh order), ≥ 1.
    pub z_pinion: u32,
    /// Gear teeth Z2, when known (gives the gear order Z1/Z2 and gear-shaft tachos).
    pub z_gear: Option<u32>,
    /// Tacho pulses per revolution; overrides the channel map's `pulses_per_rev` when given.
    pub pulses_per_rev: Option<u32>,
}

impl Kinematics {
    /// The paper's pair: Z1 = 9, Z2 = 43, pulses per rev from the channel map.
    pub fn paper() -> Self {
        Kinematics {
            z_pinion: 9,
            z_gear: Some(43),
            pulses_per_rev: None,
        }
    }

    fn check(&self) -> Result<()> {
        let bad = |name: &str, v: u32| Error::InvalidArgument {
            name: name.into(),
            value: v.to_string(),
            allowed: ">= 1".into(),
        };
        if self.z_pinion == 0 {
            return Err(bad("pinion teeth (z_pinion)", 0));
        }
        if self.z_gear == Some(0) {
            return Err(bad("gear teeth (z_gear)", 0));
        }
        if self.pulses_per_rev == Some(0) {
            return Err(bad("tacho pulses_per_rev", 0));
        }
        Ok(())
    }
}

/// Regime classification of the torque channel.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `deadband_fraction` | 0.05 | float when |T| ≤ this × the largest |smoothed T| of the recording |
/// | `floor_nm` | 1.0 | the deadband is never below this, N·m |
/// | `smoothing_s` | 0.05 | frame length of the smoothed torque track, s |
/// | `min_segment_s` | 0.5 | shorter regime runs are merged into the previous run, s |
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RegimeOptions {
    /// Deadband as a fraction of the largest |smoothed torque| (dimensionless).
    pub deadband_fraction: f64,
    /// Smallest deadband, N·m.
    pub floor_nm: f64,
    /// Smoothing frame, s.
    pub smoothing_s: f64,
    /// Shortest regime segment, s.
    pub min_segment_s: f64,
}

impl Default for RegimeOptions {
    fn default() -> Self {
        RegimeOptions {
            deadband_fraction: 0.05,
            floor_nm: 1.0,
            smoothing_s: 0.05,
            min_segment_s: 0.5,
        }
    }
}

/// Options of the feature extraction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FeatureOptions {
    /// Teeth counts and tacho pulses.
    pub kinematics: Kinematics,
    /// Pinion speed hint, rpm: the centre of the vibration speed search when there is no tacho.
    pub speed_rpm_hint: Option<f64>,
    /// Torque regime classification.
    pub regime: RegimeOptions,
}

impl FeatureOptions {
    /// Options for `kinematics`, no speed hint, default regime options.
    pub fn new(kinematics: Kinematics) -> Self {
        FeatureOptions {
            kinematics,
            speed_rpm_hint: None,
            regime: RegimeOptions::default(),
        }
    }
}

/// What a block-wise analysis computes besides the features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Products {
    /// Features, Welch spectra and order spectra averaged over blocks (`analyze`).
    #[default]
    All,
    /// Features and order spectra, no Welch spectra (`monitor`: it stores order lines, never
    /// the Welch spectrum, which is a twentieth of a channel's analysis).
    NoWelch,
    /// Features only ([`features_of`]: a signature window needs no spectra).
    FeaturesOnly,
}

/// Block length and hop of the block-wise analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlockOptions {
    /// Block length, s (default 10 s). A recording shorter than 1.5 blocks is one block; a tail
    /// shorter than half a block joins the last block.
    pub block_s: f64,
    /// Hop between block starts, s (default = `block_s`, no overlap); 0 < hop ≤ block.
    pub hop_s: f64,
}

impl Default for BlockOptions {
    fn default() -> Self {
        BlockOptions {
            block_s: 10.0,
            hop_s: 10.0,
        }
    }
}

/// Torque regime.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// Positive input torque above the deadband.
    Drive,
    /// Negative input torque below −deadband (engine braking, overrun).
    Coast,
    /// |torque| within the deadband.
    Float,
}

impl Regime {
    /// `drive`, `coast` or `float`.
    pub fn as_str(self) -> &'static str {
        match self {
            Regime::Drive => "drive",
            Regime::Coast => "coast",
            Regime::Float => "float",
        }
    }

    fn of(t_nm: f64, deadband_nm: f64) -> Regime {
        if t_nm > deadband_nm {
            Regime::Drive
        } else if t_nm < -deadband_nm {
            Regime::Coast
        } else {
            Regime::Float
        }
    }
}

/// A run of one regime.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RegimeSegment {
    /// Regime of the run.
    pub regime: Regime,
    /// Start, s from the start of the recording.
    pub t_start_s: f64,
    /// End, s from the start of the recording.
    pub t_end_s: f64,
}

/// Share of the time in each regime (dimensionless, sum 1).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RegimeFractions {
    /// Drive share.
    pub drive: f64,
    /// Coast share.
    pub coast: f64,
    /// Float share.
    pub float: f64,
}

/// Where the speed came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SpeedSource {
    /// A tachometer channel.
    Tacho {
        /// Channel name.
        channel: String,
        /// Pulses per revolution of the shaft it sees.
        pulses_per_rev: u32,
        /// Shaft it sees.
        shaft: Shaft,
    },
    /// The vibration peak near the mesh order of a channel.
    Vibration {
        /// Channel used.
        channel: String,
        /// Frequency of the mesh peak (last block), Hz.
        peak_hz: f64,
        /// Why the tacho channel was not used, when the map has one that gave no speed.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tacho_unusable: Option<String>,
    },
    /// The speed hint, unverified (no peak found near it).
    Given,
}

/// Torque and regime of a block or recording (first torque channel).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TorqueFeatures {
    /// Torque channel used.
    pub channel: String,
    /// Mean torque, N·m.
    pub torque_nm_mean: f64,
    /// Smallest sample, N·m.
    pub torque_nm_min: f64,
    /// Largest sample, N·m.
    pub torque_nm_max: f64,
    /// Ripple: standard deviation of the torque about its mean, N·m.
    pub torque_nm_ripple_rms: f64,
    /// Regime deadband used, N·m.
    pub deadband_nm: f64,
    /// Regime holding the largest share of the time.
    pub regime: Regime,
    /// Share of time in each regime.
    pub regime_fractions: RegimeFractions,
    /// Regime runs, in time order.
    pub segments: Vec<RegimeSegment>,
}

/// Operating point of a block or recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatingPointFeatures {
    /// Mean pinion speed, rpm.
    pub speed_rpm_mean: f64,
    /// Lowest per-revolution pinion speed, rpm (= mean when estimated).
    pub speed_rpm_min: f64,
    /// Highest per-revolution pinion speed, rpm (= mean when estimated).
    pub speed_rpm_max: f64,
    /// True when the speed was not measured by a tacho.
    pub speed_estimated: bool,
    /// Where the speed came from.
    pub speed_source: SpeedSource,
    /// Mean mesh frequency Z1 × speed / 60, Hz.
    pub mesh_hz_mean: f64,
    /// Pinion revolutions within the block or recording.
    pub pinion_revs: f64,
    /// Meshing cycles within the block or recording (pinion revs × Z1).
    pub meshing_cycles: f64,
    /// Torque and regime; `None` without a torque channel.
    pub torque: Option<TorqueFeatures>,
}

/// A named order of one channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrderFeature {
    /// Name: `pinion_1x`, `pinion_2x`, `gear_1x`, `mesh_0.5x`, `mesh_1x`..`mesh_4x`, `mesh_1x_sb±1/2`.
    pub name: String,
    /// Order re pinion.
    pub order: f64,
    /// Peak amplitude in the channel unit, or `above_nyquist`.
    pub value: OrderValue,
    /// Amplitude over the channel's AC RMS (dimensionless); `None` when above Nyquist or RMS = 0.
    pub amplitude_over_rms: Option<f64>,
}

impl OrderFeature {
    /// The amplitude, or `None` when the order is above Nyquist.
    pub fn amplitude(&self) -> Option<f64> {
        match self.value {
            OrderValue::Amplitude(a) => Some(a),
            OrderValue::AboveNyquist { .. } => None,
        }
    }
}

/// TSA gear condition metrics of one shaft (dimensionless; `None` where undefined): the pinion
/// shaft in [`ChannelFeatures::gear`], the gear shaft in [`ChannelFeatures::gear_shaft`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GearFeatures {
    /// FM0.
    pub fm0: Option<f64>,
    /// FM4 (Pearson kurtosis of the difference signal).
    pub fm4: Option<f64>,
    /// M6A.
    pub m6a: Option<f64>,
    /// M8A.
    pub m8a: Option<f64>,
    /// Energy ratio RMS(difference) / RMS(regular).
    pub er: Option<f64>,
    /// Sideband level factor at the first mesh harmonic.
    pub slf: Option<f64>,
    /// NA4 over the run's blocks so far.
    pub na4: Option<f64>,
}

/// One wavelet-packet band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WaveletBand {
    /// Lower band edge, Hz.
    pub low_hz: f64,
    /// Upper band edge, Hz.
    pub high_hz: f64,
    /// Share of the energy (dimensionless).
    pub fraction: f64,
}

/// Features of one channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelFeatures {
    /// Channel name.
    pub channel: String,
    /// What it measures.
    pub kind: ChannelKind,
    /// Unit of every value below that is not dimensionless (e.g. `m/s^2`).
    pub unit: String,
    /// Time-domain statistics (mean, rms, peak, peak_to_peak in `unit`; crest_factor, skewness, kurtosis dimensionless).
    pub stats: Stats,
    /// AC RMS (standard deviation, population), `unit`.
    pub rms_ac: f64,
    /// Named order amplitudes.
    pub orders: Vec<OrderFeature>,
    /// Envelope-spectrum amplitude at pinion order 1 of the band around the mesh order, `unit`.
    pub envelope_pinion_1x: Option<f64>,
    /// Envelope band (low, high) in orders; `None` when no band fits.
    pub envelope_band_orders: Option<(f64, f64)>,
    /// TSA gear metrics on the pinion shaft (mesh order Z1).
    pub gear: GearFeatures,
    /// TSA gear metrics on the gear shaft (mesh order Z2 there; TSA over gear revolutions,
    /// [`crate::dsp::tsa_gear::tsa_gear_shaft`]); NA4 over the run's blocks as for `gear`. `None`
    /// when the gear tooth count is unknown or the block holds fewer than 2 complete gear
    /// revolutions.
    #[serde(default)]
    pub gear_shaft: Option<GearFeatures>,
    /// Wavelet-packet energy fractions (db4, level 3, periodization, frequency order); `None` for a zero signal.
    pub wavelet_bands: Option<Vec<WaveletBand>>,
}

impl ChannelFeatures {
    /// The order called `name` (e.g. `mesh_1x`).
    pub fn order(&self, name: &str) -> Option<&OrderFeature> {
        self.orders.iter().find(|o| o.name == name)
    }
}

/// Features of one block or one whole recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// Start, s from the start of the recording.
    pub t_start_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Kinematics used.
    pub kinematics: Kinematics,
    /// Angle grid of the order analysis, samples per pinion revolution (first block for aggregates).
    pub samples_per_rev: usize,
    /// Operating point.
    pub operating_point: OperatingPointFeatures,
    /// Per-channel features (every channel except tachos).
    pub channels: Vec<ChannelFeatures>,
}

impl Features {
    /// The features of channel `name`.
    pub fn channel(&self, name: &str) -> Option<&ChannelFeatures> {
        self.channels.iter().find(|c| c.channel == name)
    }

    /// Every number in the features, for checks (NaN would show here, never in JSON as `null`).
    pub fn numbers(&self) -> Vec<f64> {
        let op = &self.operating_point;
        let mut v = vec![
            self.t_start_s,
            self.duration_s,
            self.sample_rate_hz,
            op.speed_rpm_mean,
            op.speed_rpm_min,
            op.speed_rpm_max,
            op.mesh_hz_mean,
            op.pinion_revs,
            op.meshing_cycles,
        ];
        if let Some(t) = &op.torque {
            v.extend([
                t.torque_nm_mean,
                t.torque_nm_min,
                t.torque_nm_max,
                t.torque_nm_ripple_rms,
                t.deadband_nm,
                t.regime_fractions.drive,
                t.regime_fractions.coast,
                t.regime_fractions.float,
            ]);
        }
        for c in &self.channels {
            let s = &c.stats;
            v.extend([s.mean, s.rms, s.peak, s.peak_to_peak, c.rms_ac]);
            v.extend(s.crest_factor);
            v.extend(s.skewness);
            v.extend(s.kurtosis);
            for o in &c.orders {
                v.push(o.order);
                match o.value {
                    OrderValue::Amplitude(a) => v.push(a),
                    OrderValue::AboveNyquist { freq_hz, limit_hz } => v.extend([freq_hz, limit_hz]),
                }
                v.extend(o.amplitude_over_rms);
            }
            v.extend(c.envelope_pinion_1x);
            for g in std::iter::once(&c.gear).chain(&c.gear_shaft) {
                v.extend(
                    [g.fm0, g.fm4, g.m6a, g.m8a, g.er, g.slf, g.na4]
                        .into_iter()
                        .flatten(),
                );
            }
            for b in c.wavelet_bands.iter().flatten() {
                v.extend([b.low_hz, b.high_hz, b.fraction]);
            }
        }
        v
    }
}

/// One row of the per-block table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockRow {
    /// Block index, from 0.
    pub index: usize,
    /// Start, s.
    pub t_start_s: f64,
    /// Meshing cycles from the start of the recording to the end of the block (pinion revs × Z1).
    pub meshing_cycles: f64,
    /// The block's features.
    pub features: Features,
}

/// Mean amplitude spectrum of one channel (one-sided, peak amplitude, Hann).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelSpectrum {
    /// Channel name.
    pub channel: String,
    /// Unit of the amplitudes.
    pub unit: String,
    /// Amplitude per bin of [`Analysis::spectrum_freq_hz`].
    pub amplitude: Vec<f64>,
}

/// Order spectrum of one channel (first block's order grid).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelOrderSpectrum {
    /// Channel name.
    pub channel: String,
    /// Orders re pinion.
    pub order: Vec<f64>,
    /// Mean amplitude over blocks, channel unit.
    pub amplitude: Vec<f64>,
}

/// Result of a block-wise analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// Recording analysed.
    pub source: PathBuf,
    /// Aggregate features of the whole recording.
    pub features: Features,
    /// Per-block features.
    pub blocks: Vec<BlockRow>,
    /// Bin frequencies of the spectra, Hz.
    pub spectrum_freq_hz: Vec<f64>,
    /// Frame length of the spectra, samples.
    pub spectrum_frame_len: usize,
    /// Mean spectra per channel (not tachos).
    pub spectra: Vec<ChannelSpectrum>,
    /// Mean order spectra per channel (not tachos).
    pub order_spectra: Vec<ChannelOrderSpectrum>,
    /// Speed profile: (t in s, pinion rpm), one point per revolution (or per block when estimated).
    pub speed_profile_rpm: Vec<(f64, f64)>,
}

/// Frame length of the averaged spectra: the power of two nearest to 1 s (≈ 1 Hz bins), at most
/// the largest power of two ≤ `frames`, at least 16.
pub fn spectrum_frame_len(sample_rate_hz: f64, frames: usize) -> usize {
    let target = (sample_rate_hz.max(16.0) as usize).next_power_of_two();
    let cap = if frames >= 16 {
        1usize << (usize::BITS - 1 - frames.leading_zeros())
    } else {
        16
    };
    target.min(cap).max(16)
}

// ---------------------------------------------------------------- streaming moments

/// Central moments merged chunk by chunk (Pébay 2008), each sample seen once.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: f64,
    mean: f64,
    m2: f64,
    m3: f64,
    m4: f64,
    min: f64,
    max: f64,
}

/// Samples per chunk of [`Moments::of`]: small enough that a chunk's second pass reads it from
/// cache, so a long signal is read from memory once.
const MOMENT_CHUNK: usize = 2048;

impl Moments {
    /// Moments of `x`, chunk by chunk (two passes over each cached chunk), merged.
    fn of(x: &[f64]) -> Moments {
        x.chunks(MOMENT_CHUNK)
            .map(Moments::of_chunk)
            .fold(Moments::default(), Moments::merge)
    }

    /// Two-pass moments of one chunk: the mean, then central sums about it.
    fn of_chunk(x: &[f64]) -> Moments {
        let n = x.len() as f64;
        if x.is_empty() {
            return Moments::default();
        }
        // Four interleaved lanes: independent add chains, combined pairwise.
        let chunks = x.chunks_exact(4);
        let rest = chunks.remainder();
        let mut s = [0.0f64; 4];
        for c in chunks.clone() {
            for l in 0..4 {
                s[l] += c[l];
            }
        }
        for &v in rest {
            s[0] += v;
        }
        let mean = ((s[0] + s[1]) + (s[2] + s[3])) / n;
        let mut acc = [[0.0f64; 3]; 4];
        let (mut lo, mut hi) = ([f64::INFINITY; 4], [f64::NEG_INFINITY; 4]);
        let mut add = |l: usize, v: f64| {
            let d = v - mean;
            let d2 = d * d;
            acc[l][0] += d2;
            acc[l][1] += d2 * d;
            acc[l][2] += d2 * d2;
            lo[l] = lo[l].min(v);
            hi[l] = hi[l].max(v);
        };
        for c in chunks {
            for (l, &v) in c.iter().enumerate() {
                add(l, v);
            }
        }
        for &v in rest {
            add(0, v);
        }
        let f = |k: usize| (acc[0][k] + acc[1][k]) + (acc[2][k] + acc[3][k]);
        Moments {
            n,
            mean,
            m2: f(0),
            m3: f(1),
            m4: f(2),
            min: lo.iter().fold(f64::INFINITY, |a, &b| a.min(b)),
            max: hi.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b)),
        }
    }

    fn merge(self, b: Moments) -> Moments {
        if self.n == 0.0 {
            return b;
        }
        if b.n == 0.0 {
            return self;
        }
        let (na, nb) = (self.n, b.n);
        let n = na + nb;
        let d = b.mean - self.mean;
        let d2 = d * d;
        let mean = self.mean + d * nb / n;
        let m2 = self.m2 + b.m2 + d2 * na * nb / n;
        let m3 = self.m3
            + b.m3
            + d2 * d * na * nb * (na - nb) / (n * n)
            + 3.0 * d * (na * b.m2 - nb * self.m2) / n;
        let m4 = self.m4
            + b.m4
            + d2 * d2 * na * nb * (na * na - na * nb + nb * nb) / (n * n * n)
            + 6.0 * d2 * (na * na * b.m2 + nb * nb * self.m2) / (n * n)
            + 4.0 * d * (na * b.m3 - nb * self.m3) / n;
        Moments {
            n,
            mean,
            m2,
            m3,
            m4,
            min: self.min.min(b.min),
            max: self.max.max(b.max),
        }
    }

    /// (Stats, AC RMS); the same zero-variance rule as [`Stats::of`].
    fn stats(&self) -> (Stats, f64) {
        let n = self.n.max(1.0);
        let var = (self.m2 / n).max(0.0);
        let rms = (var + self.mean * self.mean).sqrt();
        let peak = self.min.abs().max(self.max.abs());
        let zero_var = var <= (1e-15 * self.mean.abs()).powi(2) || var == 0.0;
        let skewness = (!zero_var)
            .then(|| (self.m3 / n) / var.powf(1.5))
            .filter(|v| v.is_finite());
        let kurtosis = (!zero_var)
            .then(|| (self.m4 / n) / (var * var))
            .filter(|v| v.is_finite());
        let crest_factor = (rms > 0.0).then(|| peak / rms).filter(|v| v.is_finite());
        (
            Stats {
                mean: self.mean,
                rms,
                peak,
                peak_to_peak: self.max - self.min,
                crest_factor,
                skewness,
                kurtosis,
            },
            var.sqrt(),
        )
    }
}

// ---------------------------------------------------------------- frame sources

/// Where blocks come from: a file reader (frames buffered as they are read) or a recording in
/// memory (blocks are slices of its channels, never copied). Frame indices are absolute.
trait FrameSource {
    /// Makes frames up to `end` available, fewer at the end of the data; returns the end of
    /// what is available.
    fn fill(&mut self, end: usize) -> Result<usize>;
    /// Frames `start..end` of every channel; all must be available and not yet released.
    fn frames(&self, start: usize, end: usize) -> Vec<&[f64]>;
    /// Frames before `start` are no longer needed.
    fn release(&mut self, start: usize);
}

/// A file read block by block into one buffer per channel.
struct Buffered<'a> {
    reader: &'a mut RecordingReader,
    buf: Vec<Vec<f64>>,
    /// Absolute index of `buf[_][0]`.
    first: usize,
    eof: bool,
}

impl FrameSource for Buffered<'_> {
    fn fill(&mut self, end: usize) -> Result<usize> {
        while !self.eof && self.first + self.buf[0].len() < end {
            let want = end - self.first - self.buf[0].len();
            if self.reader.next_block_into(&mut self.buf, want)? == 0 {
                self.eof = true;
            }
        }
        Ok(self.first + self.buf[0].len())
    }

    fn frames(&self, start: usize, end: usize) -> Vec<&[f64]> {
        self.buf
            .iter()
            .map(|c| &c[start - self.first..end - self.first])
            .collect()
    }

    fn release(&mut self, start: usize) {
        let drain = start.saturating_sub(self.first).min(self.buf[0].len());
        for c in &mut self.buf {
            c.drain(..drain);
        }
        self.first += drain;
    }
}

struct MemorySource<'a> {
    rec: &'a Recording,
}

impl FrameSource for MemorySource<'_> {
    fn fill(&mut self, end: usize) -> Result<usize> {
        Ok(end.min(self.rec.frames()))
    }

    fn frames(&self, start: usize, end: usize) -> Vec<&[f64]> {
        self.rec
            .channels
            .iter()
            .map(|c| &c.samples[start..end])
            .collect()
    }

    fn release(&mut self, _start: usize) {}
}

// ---------------------------------------------------------------- per-block analysis

/// Pinion revolution start times (s, relative to the block) and the speed description.
struct BlockSpeed {
    rev_times_s: Vec<f64>,
    per_rev: Vec<(f64, f64)>,
    mean: f64,
    min: f64,
    max: f64,
    estimated: bool,
    source: SpeedSource,
}

fn block_speed(
    data: &[&[f64]],
    specs: &[ChannelSpec],
    fs: f64,
    opts: &FeatureOptions,
    path: &std::path::Path,
) -> Result<BlockSpeed> {
    let k = &opts.kinematics;
    let z = f64::from(k.z_pinion);
    let duration = data.first().map_or(0, |c| c.len()) as f64 / fs;
    // A tacho that gives no speed (no pulses, < 2 revolutions) falls back to the vibration
    // estimate when the user gave a speed hint; the reason travels with the speed source.
    let mut tacho_unusable: Option<String> = None;
    'tacho: {
        let Some(i) = specs.iter().position(|s| s.kind == ChannelKind::Tacho) else {
            break 'tacho;
        };
        {
            let spec = &specs[i];
            let ppr = k.pulses_per_rev.or(spec.pulses_per_rev).unwrap_or(1);
            let shaft = spec.shaft.unwrap_or(Shaft::Pinion);
            let topts = TachoOptions {
                pulses_per_rev: ppr,
                channel: spec.name.clone(),
                ..TachoOptions::default()
            };
            let wrap = |e| Error::InChannel {
                channel: spec.name.clone(),
                source: Box::new(e),
            };
            let t = match analyze_tacho(data[i], fs, &topts) {
                Ok(t) => t,
                Err(e @ (Error::NoTachoPulses { .. } | Error::TooFewRevolutions { .. }))
                    if opts.speed_rpm_hint.is_some() =>
                {
                    tacho_unusable = Some(format!("tacho `{}`: {e}", spec.name));
                    break 'tacho;
                }
                Err(e) => return Err(wrap(e)),
            };
            let (rev_times_s, ratio) = match shaft {
                Shaft::Pinion => (t.rev_times_s.clone(), 1.0),
                Shaft::Gear => {
                    let zg = k.z_gear.ok_or_else(|| Error::InvalidArgument {
                        name: format!("gear teeth (tacho `{}` is on the gear shaft)", spec.name),
                        value: "unknown".into(),
                        allowed: "a gear tooth count (--gear-teeth or a model file)".into(),
                    })?;
                    let ratio = f64::from(zg) / z;
                    let curve = ShaftAngle::from_rev_times(&t.rev_times_s).map_err(wrap)?;
                    let pinion_revs = (curve.end_revs() - curve.start_revs()) * ratio;
                    let times = (0..=pinion_revs.floor() as usize)
                        .map(|r| curve.time_at(curve.start_revs() + r as f64 / ratio))
                        .collect();
                    (times, ratio)
                }
            };
            let per_rev: Vec<(f64, f64)> = t
                .speed_rpm_per_rev
                .iter()
                .map(|&(tm, rpm)| (tm, rpm * ratio))
                .collect();
            let mean = match (rev_times_s.first(), rev_times_s.last()) {
                (Some(&a), Some(&b)) if rev_times_s.len() >= 2 && b > a => {
                    60.0 * (rev_times_s.len() - 1) as f64 / (b - a)
                }
                _ => {
                    return Err(wrap(Error::TooFewRevolutions {
                        needed: 2,
                        got: rev_times_s.len().saturating_sub(1),
                    }));
                }
            };
            let min = per_rev.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let max = per_rev.iter().map(|p| p.1).fold(0.0, f64::max);
            return Ok(BlockSpeed {
                rev_times_s,
                mean,
                min: if min.is_finite() { min } else { mean },
                max: max.max(mean),
                per_rev,
                estimated: false,
                source: SpeedSource::Tacho {
                    channel: spec.name.clone(),
                    pulses_per_rev: ppr,
                    shaft,
                },
            });
        }
    }
    let Some(hint) = opts.speed_rpm_hint else {
        return Err(Error::NoSpeedSource {
            path: path.to_path_buf(),
            detail: "the channel map has no tacho channel and no speed hint was given".into(),
        });
    };
    let vib = specs
        .iter()
        .position(|s| s.kind == ChannelKind::Acceleration)
        .or_else(|| specs.iter().position(|s| s.kind != ChannelKind::Tacho));
    let (rpm, source) = match vib {
        Some(i) => {
            match estimate_speed_from_vibration(data[i], fs, z, hint, SPEED_SEARCH_FRACTION) {
                Ok(e) => (
                    e.speed_rpm,
                    SpeedSource::Vibration {
                        channel: specs[i].name.clone(),
                        peak_hz: e.peak_hz,
                        tacho_unusable: tacho_unusable.clone(),
                    },
                ),
                Err(Error::NoSpectralPeak { .. }) => (hint, SpeedSource::Given),
                Err(e) => {
                    return Err(Error::InChannel {
                        channel: specs[i].name.clone(),
                        source: Box::new(e),
                    });
                }
            }
        }
        None => (hint, SpeedSource::Given),
    };
    let period = 60.0 / rpm;
    let last = (data.first().map_or(0, |c| c.len()).saturating_sub(1)) as f64 / fs;
    let revs = (last / period).floor() as usize;
    let rev_times_s: Vec<f64> = (0..=revs).map(|r| r as f64 * period).collect();
    Ok(BlockSpeed {
        rev_times_s,
        per_rev: vec![(0.5 * duration, rpm)],
        mean: rpm,
        min: rpm,
        max: rpm,
        estimated: true,
        source,
    })
}

/// Everything one block yields.
struct BlockOut {
    features: Features,
    residuals: Vec<Option<Vec<f64>>>,
    gear_shaft_residuals: Vec<Option<Vec<f64>>>,
    spectra: Vec<Option<Vec<f64>>>,
    order_spectra: Vec<OrderSpectrum>,
    speed_points: Vec<(f64, f64)>,
    revs_first_hop: f64,
    torque: Option<(String, Moments)>,
    /// (channel index in the recording, moments of the block) of every analysed channel.
    moments: Vec<(usize, Moments)>,
}

struct ChannelOut {
    features: ChannelFeatures,
    residual: Option<Vec<f64>>,
    gear_shaft_residual: Option<Vec<f64>>,
    spectrum: Option<Vec<f64>>,
    order_spectrum: OrderSpectrum,
    moments: Moments,
}

/// Samples per revolution at which the mesh-band envelope is evaluated (when the angle signal
/// has more): the analytic signal is exact at those samples ([`band_envelope_strided`]), but
/// |z| is not band-limited (it has cusps where z nears 0), so the envelope's order-1 line
/// computed from fewer samples per revolution picks up |z|'s content at orders m ± 1. Measured
/// on the 150 channels of the bundled recordings against 128 samples/rev: at 64 the line moves
/// by a median 5e-4 of itself (at most 3 %, on a line at 1e-3 of the envelope mean, i.e. at its
/// noise level); at 32 by 3e-3 (at most 13 %). 128 vs 256 differ by a median 9e-5.
const ENVELOPE_SAMPLES_PER_REV: usize = 64;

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

#[allow(clippy::too_many_arguments)]
fn analyze_channel(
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
    let tsa = tsa_from_angle(&full)?;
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
            &full,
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
            Err(Error::TooFewRevolutions { .. }) => (None, None),
            Err(e) => return Err(e),
        },
        None => (None, None),
    };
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
            Err(Error::ZeroTotal { .. } | Error::LevelTooDeep { .. }) => None,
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
    let has_residual = signals.residual.iter().any(|v| *v != 0.0);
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
        residual: has_residual.then_some(signals.residual),
        gear_shaft_residual,
        spectrum,
        order_spectrum: ospec,
        moments,
    })
}

#[allow(clippy::too_many_arguments)]
fn analyze_block(
    data: &[&[f64]],
    specs: &[ChannelSpec],
    fs: f64,
    t0: f64,
    hop_s: f64,
    opts: &FeatureOptions,
    frame_len: Option<usize>,
    path: &std::path::Path,
) -> Result<BlockOut> {
    let frames = data.first().map_or(0, |c| c.len());
    let duration_s = frames as f64 / fs;
    let speed = block_speed(data, specs, fs, opts, path)?;
    let spr = min_samples_per_rev(fs, &speed.rev_times_s)?
        .max(MIN_SAMPLES_PER_REV)
        .max((8 * opts.kinematics.z_pinion as usize + 16).next_power_of_two());
    let set = OrderSet {
        z_pinion: opts.kinematics.z_pinion,
        z_gear: opts.kinematics.z_gear,
    };
    let curve = ShaftAngle::from_rev_times(&speed.rev_times_s)?;
    let grid = AngleGrid::new(frames, fs, &speed.rev_times_s, spr)?;
    let revs = (curve.revs_at(duration_s) - curve.revs_at(0.0)).max(0.0);
    let revs_first_hop = (curve.revs_at(hop_s.min(duration_s)) - curve.revs_at(0.0)).max(0.0);
    let idx: Vec<usize> = (0..specs.len())
        .filter(|&i| specs[i].kind != ChannelKind::Tacho)
        .collect();
    let in_channel = |i: usize| {
        let channel = specs[i].name.clone();
        move |e: Error| Error::InChannel {
            channel,
            source: Box::new(e),
        }
    };
    for &i in &idx {
        validate::finite(data[i], "signal samples").map_err(in_channel(i))?;
    }
    // All channels resampled in one pass over the grid's weights.
    let signals: Vec<&[f64]> = idx.iter().map(|&i| data[i]).collect();
    let angles = grid.resample_many_finite(&signals);
    let outs: Vec<ChannelOut> = idx
        .par_iter()
        .zip(angles)
        .map(|(&i, full)| {
            analyze_channel(data[i], &specs[i], fs, &speed, full, spr, &set, frame_len)
                .map_err(in_channel(i))
        })
        .collect::<Result<_>>()?;
    let moments: Vec<(usize, Moments)> = idx
        .iter()
        .zip(&outs)
        .map(|(&i, o)| (i, o.moments))
        .collect();
    let torque = specs
        .iter()
        .position(|s| s.kind == ChannelKind::Torque)
        .and_then(|i| {
            let m = moments.iter().find(|(j, _)| *j == i)?.1;
            Some((specs[i].name.clone(), m))
        });
    let z = f64::from(opts.kinematics.z_pinion);
    let mut channels = Vec::with_capacity(outs.len());
    let mut residuals = Vec::with_capacity(outs.len());
    let mut gear_shaft_residuals = Vec::with_capacity(outs.len());
    let mut spectra = Vec::with_capacity(outs.len());
    let mut order_spectra = Vec::with_capacity(outs.len());
    for o in outs {
        channels.push(o.features);
        residuals.push(o.residual);
        gear_shaft_residuals.push(o.gear_shaft_residual);
        spectra.push(o.spectrum);
        order_spectra.push(o.order_spectrum);
    }
    Ok(BlockOut {
        features: Features {
            t_start_s: t0,
            duration_s,
            sample_rate_hz: fs,
            kinematics: opts.kinematics,
            samples_per_rev: spr,
            operating_point: OperatingPointFeatures {
                speed_rpm_mean: speed.mean,
                speed_rpm_min: speed.min,
                speed_rpm_max: speed.max,
                speed_estimated: speed.estimated,
                speed_source: speed.source.clone(),
                mesh_hz_mean: z * speed.mean / 60.0,
                pinion_revs: revs,
                meshing_cycles: revs * z,
                torque: None,
            },
            channels,
        },
        residuals,
        gear_shaft_residuals,
        spectra,
        order_spectra,
        speed_points: speed.per_rev.iter().map(|&(t, r)| (t + t0, r)).collect(),
        revs_first_hop,
        torque,
        moments,
    })
}

// ---------------------------------------------------------------- torque track and regimes

/// Smoothed torque: means over fixed frames, fed sample by sample (each sample once).
#[derive(Debug, Default)]
struct TorqueTrack {
    frame: usize,
    sum: f64,
    count: usize,
    next_index: usize,
    points: Vec<(f64, f64)>,
}

impl TorqueTrack {
    fn push(&mut self, x: &[f64], fs: f64) {
        for &v in x {
            self.sum += v;
            self.count += 1;
            if self.count == self.frame {
                self.emit(fs);
            }
        }
    }

    fn emit(&mut self, fs: f64) {
        if self.count > 0 {
            let centre = (self.next_index as f64 + 0.5 * self.count as f64) / fs;
            self.points.push((centre, self.sum / self.count as f64));
            self.next_index += self.count;
            self.sum = 0.0;
            self.count = 0;
        }
    }
}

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

fn torque_features(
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

// ---------------------------------------------------------------- drivers

/// Folds each block into running sums as soon as it is analysed, so that memory stays bounded by
/// one block plus the small per-block features, whatever the recording's length.
#[derive(Default)]
struct Reducer {
    products: Products,
    blocks: Vec<(Features, Option<(String, Moments)>)>,
    residual_hist: Vec<Vec<Vec<f64>>>,
    gear_shaft_residual_hist: Vec<Vec<Vec<f64>>>,
    spec_sum: Vec<Vec<f64>>,
    spec_cnt: Vec<f64>,
    ord_sum: Vec<OrderSum>,
    speed: Vec<(f64, f64)>,
}

/// Running sum of one channel's order spectra on the first block's order grid.
struct OrderSum {
    /// Revolutions of the first block (its bins per order).
    revs: usize,
    order: Vec<f64>,
    sum: Vec<f64>,
}

impl Reducer {
    fn add(&mut self, out: BlockOut) -> Result<()> {
        let mut f = out.features;
        let n_ch = f.channels.len();
        if self.blocks.is_empty() {
            self.residual_hist = vec![Vec::new(); n_ch];
            self.gear_shaft_residual_hist = vec![Vec::new(); n_ch];
            self.spec_sum = out
                .spectra
                .iter()
                .map(|s| vec![0.0; s.as_ref().map_or(0, Vec::len)])
                .collect();
            self.spec_cnt = vec![0.0; n_ch];
        }
        for (c, cf) in f.channels.iter_mut().enumerate() {
            let trend = |hist: &mut Vec<Vec<f64>>, r: &Vec<f64>| -> Result<Option<f64>> {
                if hist.last().is_some_and(|p| p.len() != r.len()) {
                    hist.clear();
                }
                hist.push(r.clone());
                Ok(na4(hist)
                    .map_err(|e| Error::InChannel {
                        channel: cf.channel.clone(),
                        source: Box::new(e),
                    })?
                    .filter(|v| v.is_finite()))
            };
            if let Some(Some(r)) = out.residuals.get(c) {
                let v = trend(&mut self.residual_hist[c], r)?;
                cf.gear.na4 = v;
            }
            if let (Some(Some(r)), Some(hist)) = (
                out.gear_shaft_residuals.get(c),
                self.gear_shaft_residual_hist.get_mut(c),
            ) {
                let v = trend(hist, r)?;
                if let Some(g) = cf.gear_shaft.as_mut() {
                    g.na4 = v;
                }
            }
            if let (Some(Some(sp)), Some(sum)) = (out.spectra.get(c), self.spec_sum.get_mut(c))
                && sp.len() == sum.len()
                && !sum.is_empty()
            {
                for (a, v) in sum.iter_mut().zip(sp) {
                    *a += v;
                }
                self.spec_cnt[c] += 1.0;
            }
        }
        if matches!(self.products, Products::All | Products::NoWelch) {
            if self.ord_sum.is_empty() {
                // The first block's order spectra become the sums, on their own grids.
                self.ord_sum = out
                    .order_spectra
                    .into_iter()
                    .map(|o| OrderSum {
                        revs: o.revs,
                        order: o.order,
                        sum: o.amplitude,
                    })
                    .collect();
            } else {
                for (os, acc) in out.order_spectra.iter().zip(&mut self.ord_sum) {
                    if os.revs == acc.revs && os.amplitude.len() == acc.sum.len() {
                        for (a, v) in acc.sum.iter_mut().zip(&os.amplitude) {
                            *a += v;
                        }
                    } else {
                        for (a, &ord) in acc.sum.iter_mut().zip(&acc.order) {
                            *a += interp_order(os, ord);
                        }
                    }
                }
            }
        }
        for p in out.speed_points {
            if self.speed.last().is_none_or(|l| p.0 > l.0) {
                self.speed.push(p);
            }
        }
        self.blocks.push((f, out.torque));
        Ok(())
    }
}

fn check_block_options(b: &BlockOptions) -> Result<()> {
    if !(b.block_s.is_finite() && b.block_s > 0.0) {
        return Err(Error::InvalidArgument {
            name: "block length (block_s)".into(),
            value: b.block_s.to_string(),
            allowed: "a finite length > 0 s".into(),
        });
    }
    if !(b.hop_s.is_finite() && b.hop_s > 0.0 && b.hop_s <= b.block_s) {
        return Err(Error::InvalidArgument {
            name: "block hop (hop_s)".into(),
            value: b.hop_s.to_string(),
            allowed: format!("0 < hop <= block length {} s", b.block_s),
        });
    }
    Ok(())
}

#[allow(clippy::too_many_lines)]
fn run_blocks(
    src: &mut dyn FrameSource,
    specs: &[ChannelSpec],
    fs: f64,
    path: &std::path::Path,
    opts: &FeatureOptions,
    (bopts, products): (&BlockOptions, Products),
) -> Result<Analysis> {
    opts.kinematics.check()?;
    check_block_options(bopts)?;
    if let Some(h) = opts.speed_rpm_hint
        && !(h.is_finite() && h > 0.0)
    {
        return Err(Error::InvalidArgument {
            name: "speed hint (speed_rpm)".into(),
            value: h.to_string(),
            allowed: "a finite speed > 0 rpm".into(),
        });
    }
    if specs.is_empty() {
        return Err(Error::ZeroChannels {
            path: path.to_path_buf(),
        });
    }
    if opts.speed_rpm_hint.is_none() && !specs.iter().any(|s| s.kind == ChannelKind::Tacho) {
        return Err(Error::NoSpeedSource {
            path: path.to_path_buf(),
            detail: "the channel map has no tacho channel and no speed hint was given".into(),
        });
    }
    let b = ((bopts.block_s * fs).round() as usize).max(16);
    let h = ((bopts.hop_s * fs).round() as usize).clamp(1, b);
    let limit = b + b / 2;
    // Blocks that neither overlap nor leave gaps: block k is frames [k·b, (k+1)·b), the last
    // one up to 1.5·b.
    let partition = h == b;
    let torque_idx = specs.iter().position(|s| s.kind == ChannelKind::Torque);
    let mut moments = vec![Moments::default(); specs.len()];
    let mut track = TorqueTrack {
        frame: ((opts.regime.smoothing_s * fs).round() as usize).max(1),
        ..TorqueTrack::default()
    };
    let mut start_frame = 0usize;
    let mut available = 0usize;
    let mut analyzed_until = 0usize;
    let mut frame_len: Option<usize> = None;
    let mut reducer = Reducer {
        products,
        ..Reducer::default()
    };
    let mut revs_before = 0.0;
    let mut cum_cycles = Vec::new();
    let z = f64::from(opts.kinematics.z_pinion);
    loop {
        let want = start_frame + limit;
        let now = src.fill(want)?;
        let eof = now < want;
        if now > available {
            // Each frame feeds the running moments (unless the blocks partition the recording:
            // then the blocks' own moments are merged) and the torque track once, on arrival.
            for (c, f) in src.frames(available, now).iter().enumerate() {
                if !partition {
                    moments[c] = moments[c].merge(Moments::of(f));
                }
                if Some(c) == torque_idx {
                    track.push(f, fs);
                }
            }
            available = now;
        }
        let len = available - start_frame;
        if len == 0 || (eof && available <= analyzed_until) {
            break;
        }
        let take = if eof && len <= limit { len } else { b.min(len) };
        let fl = *frame_len.get_or_insert_with(|| spectrum_frame_len(fs, take));
        let block_fl = (products == Products::All).then_some(fl);
        let block = src.frames(start_frame, start_frame + take);
        let t0 = start_frame as f64 / fs;
        let out = analyze_block(&block, specs, fs, t0, h as f64 / fs, opts, block_fl, path)
            .map_err(|e| Error::InBlock {
                path: path.to_path_buf(),
                t_start_s: t0,
                source: Box::new(e),
            })?;
        if partition {
            for &(c, m) in &out.moments {
                moments[c] = moments[c].merge(m);
            }
        }
        let total_revs = out.features.operating_point.pinion_revs;
        cum_cycles.push((revs_before + total_revs) * z);
        revs_before += out.revs_first_hop;
        analyzed_until = start_frame + take;
        reducer.add(out)?;
        if take == len && eof {
            break;
        }
        start_frame += h.min(len);
        src.release(start_frame);
    }
    track.emit(fs);
    finish(
        path, specs, fs, opts, reducer, cum_cycles, &moments, &track, frame_len,
    )
}

#[allow(clippy::too_many_arguments, clippy::too_many_lines)]
fn finish(
    path: &std::path::Path,
    specs: &[ChannelSpec],
    fs: f64,
    opts: &FeatureOptions,
    reducer: Reducer,
    cum_cycles: Vec<f64>,
    moments: &[Moments],
    track: &TorqueTrack,
    frame_len: Option<usize>,
) -> Result<Analysis> {
    if reducer.blocks.is_empty() {
        return Err(Error::TooShort {
            what: format!("{}: frames", path.display()),
            needed: 16,
            got: 0,
        });
    }
    let max_abs = track.points.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    let deadband = (opts.regime.deadband_fraction * max_abs).max(opts.regime.floor_nm);
    let n_ch = reducer.blocks[0].0.channels.len();
    let mut blocks = Vec::with_capacity(reducer.blocks.len());
    for (k, (mut f, torque)) in reducer.blocks.into_iter().enumerate() {
        if let Some((name, m)) = torque {
            f.operating_point.torque = Some(torque_features(
                &name,
                m,
                &track.points,
                f.t_start_s,
                f.t_start_s + f.duration_s,
                deadband,
                &opts.regime,
            )?);
        }
        blocks.push(BlockRow {
            index: k,
            t_start_s: f.t_start_s,
            meshing_cycles: cum_cycles.get(k).copied().unwrap_or(0.0),
            features: f,
        });
    }
    let nb = blocks.len() as f64;
    let last = &blocks[blocks.len() - 1].features;
    let first_f = &blocks[0].features;
    // Aggregate operating point.
    let total_s: f64 = blocks.iter().map(|b| b.features.duration_s).sum();
    let speed_mean = if total_s > 0.0 {
        blocks
            .iter()
            .map(|b| b.features.operating_point.speed_rpm_mean * b.features.duration_s)
            .sum::<f64>()
            / total_s
    } else {
        first_f.operating_point.speed_rpm_mean
    };
    let speed_min = blocks
        .iter()
        .map(|b| b.features.operating_point.speed_rpm_min)
        .fold(f64::INFINITY, f64::min);
    let speed_max = blocks
        .iter()
        .map(|b| b.features.operating_point.speed_rpm_max)
        .fold(0.0, f64::max);
    let end_s = last.t_start_s + last.duration_s;
    let z = f64::from(opts.kinematics.z_pinion);
    let cycles = cum_cycles.last().copied().unwrap_or(0.0);
    let torque = match specs.iter().position(|s| s.kind == ChannelKind::Torque) {
        Some(ti) => Some(torque_features(
            &specs[ti].name,
            moments[ti],
            &track.points,
            0.0,
            end_s,
            deadband,
            &opts.regime,
        )?),
        None => None,
    };
    let op = OperatingPointFeatures {
        speed_rpm_mean: speed_mean,
        speed_rpm_min: if speed_min.is_finite() {
            speed_min
        } else {
            speed_mean
        },
        speed_rpm_max: speed_max,
        speed_estimated: blocks
            .iter()
            .any(|b| b.features.operating_point.speed_estimated),
        speed_source: last.operating_point.speed_source.clone(),
        mesh_hz_mean: z * speed_mean / 60.0,
        pinion_revs: cycles / z,
        meshing_cycles: cycles,
        torque,
    };
    // Aggregate channels.
    let non_tacho: Vec<usize> = (0..specs.len())
        .filter(|&i| specs[i].kind != ChannelKind::Tacho)
        .collect();
    let mean_opt = |vals: Vec<Option<f64>>| -> Option<f64> {
        let v: Vec<f64> = vals.into_iter().flatten().collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let mut channels = Vec::with_capacity(n_ch);
    for (c, &si) in non_tacho.iter().enumerate() {
        let (stats, rms_ac) = moments[si].stats();
        let per: Vec<&ChannelFeatures> = blocks.iter().map(|b| &b.features.channels[c]).collect();
        let orders = per[0]
            .orders
            .iter()
            .enumerate()
            .map(|(oi, o0)| {
                let vals: Vec<OrderValue> = per
                    .iter()
                    .filter_map(|p| p.orders.get(oi))
                    .map(|o| o.value)
                    .collect();
                let above = vals
                    .iter()
                    .find(|v| matches!(v, OrderValue::AboveNyquist { .. }));
                let value = match above {
                    Some(v) => *v,
                    None => {
                        let s: f64 = vals
                            .iter()
                            .map(|v| match v {
                                OrderValue::Amplitude(a) => *a,
                                OrderValue::AboveNyquist { .. } => 0.0,
                            })
                            .sum();
                        OrderValue::Amplitude(s / vals.len().max(1) as f64)
                    }
                };
                let amplitude_over_rms = match value {
                    OrderValue::Amplitude(a) if rms_ac > 0.0 => {
                        Some(a / rms_ac).filter(|v| v.is_finite())
                    }
                    _ => None,
                };
                OrderFeature {
                    name: o0.name.clone(),
                    order: o0.order,
                    value,
                    amplitude_over_rms,
                }
            })
            .collect();
        let gear = GearFeatures {
            fm0: mean_opt(per.iter().map(|p| p.gear.fm0).collect()),
            fm4: mean_opt(per.iter().map(|p| p.gear.fm4).collect()),
            m6a: mean_opt(per.iter().map(|p| p.gear.m6a).collect()),
            m8a: mean_opt(per.iter().map(|p| p.gear.m8a).collect()),
            er: mean_opt(per.iter().map(|p| p.gear.er).collect()),
            slf: mean_opt(per.iter().map(|p| p.gear.slf).collect()),
            na4: per[per.len() - 1].gear.na4,
        };
        let with_gs: Vec<&GearFeatures> =
            per.iter().filter_map(|p| p.gear_shaft.as_ref()).collect();
        let gear_shaft = (!with_gs.is_empty()).then(|| GearFeatures {
            fm0: mean_opt(with_gs.iter().map(|g| g.fm0).collect()),
            fm4: mean_opt(with_gs.iter().map(|g| g.fm4).collect()),
            m6a: mean_opt(with_gs.iter().map(|g| g.m6a).collect()),
            m8a: mean_opt(with_gs.iter().map(|g| g.m8a).collect()),
            er: mean_opt(with_gs.iter().map(|g| g.er).collect()),
            slf: mean_opt(with_gs.iter().map(|g| g.slf).collect()),
            na4: per[per.len() - 1].gear_shaft.and_then(|g| g.na4),
        });
        let wb: Vec<&Vec<WaveletBand>> = per
            .iter()
            .filter_map(|p| p.wavelet_bands.as_ref())
            .collect();
        let wavelet_bands = wb.first().map(|w0| {
            w0.iter()
                .enumerate()
                .map(|(i, b0)| WaveletBand {
                    fraction: wb
                        .iter()
                        .filter_map(|w| w.get(i))
                        .map(|b| b.fraction)
                        .sum::<f64>()
                        / wb.len() as f64,
                    ..*b0
                })
                .collect()
        });
        channels.push(ChannelFeatures {
            channel: per[0].channel.clone(),
            kind: per[0].kind,
            unit: per[0].unit.clone(),
            stats,
            rms_ac,
            orders,
            envelope_pinion_1x: mean_opt(per.iter().map(|p| p.envelope_pinion_1x).collect()),
            envelope_band_orders: per[0].envelope_band_orders,
            gear,
            gear_shaft,
            wavelet_bands,
        });
    }
    let features = Features {
        t_start_s: 0.0,
        duration_s: end_s,
        sample_rate_hz: fs,
        kinematics: opts.kinematics,
        samples_per_rev: first_f.samples_per_rev,
        operating_point: op,
        channels,
    };
    // Spectra and order spectra: means over blocks.
    let fl = frame_len.unwrap_or(16);
    let spectrum_freq_hz: Vec<f64> = (0..=fl / 2).map(|k| k as f64 * fs / fl as f64).collect();
    let mut spectra = Vec::with_capacity(n_ch);
    let mut order_spectra = Vec::with_capacity(n_ch);
    let ord_iter = reducer.ord_sum.into_iter();
    for (
        ((c, &si), sum),
        OrderSum {
            order: grid,
            sum: osum,
            ..
        },
    ) in non_tacho
        .iter()
        .enumerate()
        .zip(reducer.spec_sum)
        .zip(ord_iter)
    {
        let cnt = reducer.spec_cnt.get(c).copied().unwrap_or(0.0);
        let amplitude = if cnt > 0.0 && sum.len() == fl / 2 + 1 {
            sum.into_iter().map(|a| a / cnt).collect()
        } else {
            vec![0.0; fl / 2 + 1]
        };
        spectra.push(ChannelSpectrum {
            channel: specs[si].name.clone(),
            unit: specs[si].unit.clone(),
            amplitude,
        });
        order_spectra.push(ChannelOrderSpectrum {
            channel: specs[si].name.clone(),
            order: grid,
            amplitude: osum.into_iter().map(|a| a / nb).collect(),
        });
    }
    // What the caller did not ask for is left out, not filled with zeros.
    match reducer.products {
        Products::All => {}
        Products::NoWelch => spectra.clear(),
        Products::FeaturesOnly => {
            spectra.clear();
            order_spectra.clear();
        }
    }
    let speed_profile_rpm = reducer.speed;
    debug_assert!(features.numbers().iter().all(|v| v.is_finite()));
    Ok(Analysis {
        source: path.to_path_buf(),
        features,
        blocks,
        spectrum_freq_hz,
        spectrum_frame_len: fl,
        spectra,
        order_spectra,
        speed_profile_rpm,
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

/// Linear interpolation of an order spectrum at `order` (0 outside).
fn interp_order(s: &OrderSpectrum, order: f64) -> f64 {
    let b = order * s.revs as f64;
    if !b.is_finite() || b < 0.0 {
        return 0.0;
    }
    let i = b.floor() as usize;
    let f = b - i as f64;
    match (s.amplitude.get(i), s.amplitude.get(i + 1)) {
        (Some(&a), Some(&c)) => a + f * (c - a),
        (Some(&a), None) => a,
        _ => 0.0,
    }
}

/// Block-wise analysis of a recording read through `reader` (never loaded whole): per-block
/// features and the aggregate (conventions in the module docs).
///
/// # Errors
/// Reader errors; [`Error::InvalidArgument`] for bad kinematics or block options;
/// [`Error::InBlock`] wrapping any analysis failure, with [`Error::InChannel`] inside naming the
/// channel; [`Error::NoSpeedSource`] when there is neither a tacho nor a speed hint.
pub fn analyze_blocks(
    reader: &mut RecordingReader,
    opts: &FeatureOptions,
    blocks: &BlockOptions,
) -> Result<Analysis> {
    analyze_blocks_for(reader, opts, blocks, Products::All)
}

/// As [`analyze_blocks`], computing only `products` besides the features (the spectra left out
/// are empty in the result).
///
/// # Errors
/// As [`analyze_blocks`].
pub fn analyze_blocks_for(
    reader: &mut RecordingReader,
    opts: &FeatureOptions,
    blocks: &BlockOptions,
    products: Products,
) -> Result<Analysis> {
    let info = reader.info().clone();
    // Room for one block and a half (run_blocks' read limit); the options are checked there, so
    // the capacity is only a hint, capped.
    let b = (blocks.block_s.max(0.0) * info.sample_rate_hz).round() as usize;
    let mut src = Buffered {
        reader,
        buf: vec![Vec::with_capacity((b + b / 2).clamp(16, 1 << 22)); info.channels.len()],
        first: 0,
        eof: false,
    };
    run_blocks(
        &mut src,
        &info.channels,
        info.sample_rate_hz,
        &info.source,
        opts,
        (blocks, products),
    )
}

/// Block-wise analysis of a recording in memory (the same code path as [`analyze_blocks`]).
///
/// # Errors
/// As [`analyze_blocks`].
pub fn analyze_recording(
    rec: &Recording,
    opts: &FeatureOptions,
    blocks: &BlockOptions,
) -> Result<Analysis> {
    analyze_in_memory(rec, opts, (blocks, Products::All))
}

/// As [`analyze_recording`], computing only `products` besides the features.
///
/// # Errors
/// As [`analyze_blocks`].
pub fn analyze_recording_for(
    rec: &Recording,
    opts: &FeatureOptions,
    blocks: &BlockOptions,
    products: Products,
) -> Result<Analysis> {
    analyze_in_memory(rec, opts, (blocks, products))
}

fn analyze_in_memory(
    rec: &Recording,
    opts: &FeatureOptions,
    what: (&BlockOptions, Products),
) -> Result<Analysis> {
    let specs: Vec<ChannelSpec> = rec.channels.iter().map(|c| c.spec.clone()).collect();
    let mut src = MemorySource { rec };
    run_blocks(
        &mut src,
        &specs,
        rec.sample_rate_hz,
        &rec.source,
        opts,
        what,
    )
}

/// Aggregate features of a recording in memory, with default 10 s blocks: the features of
/// [`analyze_recording`], without its spectra.
///
/// # Errors
/// As [`analyze_blocks`].
pub fn features_of(rec: &Recording, opts: &FeatureOptions) -> Result<Features> {
    Ok(analyze_in_memory(
        rec,
        opts,
        (&BlockOptions::default(), Products::FeaturesOnly),
    )?
    .features)
}
