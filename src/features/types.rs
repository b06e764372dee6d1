//! The result and option types of the feature extraction: kinematics and options, the operating
//! point, torque and regime, per-channel features ([`ChannelFeatures`]), one block's or one
//! recording's [`Features`], and the block-wise [`Analysis`] with its spectra; the feature
//! constants (wavelet, angle grid, speed search) and the spectra's frame length.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::dsp::order::OrderValue;
use crate::dsp::stats::Stats;
use crate::dsp::wavelet::Wavelet;
use crate::error::{Error, Result};
use crate::ingest::{ChannelKind, Shaft};

/// Wavelet of the packet energies.
pub const WAVELET: Wavelet = Wavelet::Db4;
/// Level of the packet energies (2³ = 8 bands).
pub const WAVELET_LEVEL: usize = 3;
/// Fewest samples per pinion revolution of the angle grid.
pub const MIN_SAMPLES_PER_REV: usize = 64;
/// Relative half-width of the speed search band when the speed is estimated from vibration
/// (the mesh family is scored, so a hint 15 % off still finds the right family).
pub const SPEED_SEARCH_FRACTION: f64 = 0.2;
/// Tooth counts accepted for Z1 and Z2 (docs/analyze.md): hypoid and bevel pinions have 3 teeth
/// or more, ring gears rarely over 100; 500 keeps the angle grid (≥ 64 samples per tooth
/// period) and the TSA buffers within memory.
pub const TEETH_RANGE: (u32, u32) = (3, 500);
/// Pinion speeds accepted, rpm (docs/analyze.md): a speed hint or a speed measured from the
/// tacho or the mesh peak outside is refused as implausible for a drive-axle bench.
pub const SPEED_RANGE_RPM: (f64, f64) = (1.0, 30_000.0);
/// Smallest hop between block starts, as a fraction of the block: at most 90 % overlap, so each
/// sample goes into at most 10 blocks and the work stays within 10× a run without overlap.
pub const MIN_HOP_FRACTION: f64 = 0.1;
/// Longest block, s.
pub const MAX_BLOCK_S: f64 = 3600.0;

/// Gear-pair kinematics for order analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Kinematics {
    /// Pinion teeth Z1 (the mesh order), in [`TEETH_RANGE`].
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

    /// # Errors
    /// [`Error::InvalidArgument`] for teeth outside [`TEETH_RANGE`] or 0 pulses per revolution.
    pub(super) fn check(&self) -> Result<()> {
        let bad = |name: &str, v: u32| Error::InvalidArgument {
            name: name.into(),
            value: v.to_string(),
            allowed: ">= 1".into(),
        };
        let (lo, hi) = TEETH_RANGE;
        let teeth = |name: &str, z: u32| {
            if (lo..=hi).contains(&z) {
                Ok(())
            } else {
                Err(Error::InvalidArgument {
                    name: name.into(),
                    value: z.to_string(),
                    allowed: format!("{lo} ≤ teeth ≤ {hi}"),
                })
            }
        };
        teeth("pinion teeth (z_pinion)", self.z_pinion)?;
        if let Some(z) = self.z_gear {
            teeth("gear teeth (z_gear)", z)?;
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
    /// Relative half-width of that search ([`SPEED_SEARCH_FRACTION`] for a user's hint; narrower
    /// for a speed already found over a longer stretch of the recording).
    #[serde(default = "default_search_fraction")]
    pub speed_search_fraction: f64,
    /// Torque regime classification.
    pub regime: RegimeOptions,
}

fn default_search_fraction() -> f64 {
    SPEED_SEARCH_FRACTION
}

impl FeatureOptions {
    /// Options for `kinematics`, no speed hint, default regime options.
    pub fn new(kinematics: Kinematics) -> Self {
        FeatureOptions {
            kinematics,
            speed_rpm_hint: None,
            speed_search_fraction: SPEED_SEARCH_FRACTION,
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
    /// Features only ([`super::features_of`]: a signature window needs no spectra).
    FeaturesOnly,
}

/// Block length and hop of the block-wise analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlockOptions {
    /// Block length, s (default 10 s; at most [`MAX_BLOCK_S`]). A recording shorter than 1.5
    /// blocks is one block; a tail shorter than half a block joins the last block.
    pub block_s: f64,
    /// Hop between block starts, s (default = `block_s`, no overlap);
    /// [`MIN_HOP_FRACTION`] × block ≤ hop ≤ block.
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

    pub(super) fn of(t_nm: f64, deadband_nm: f64) -> Regime {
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

impl OperatingPointFeatures {
    /// Speed spread (max − min) / mean (0 for a zero mean): above
    /// [`crate::features::RUNUP_SPEED_VARIATION`] the block or recording is a speed sweep.
    pub fn speed_spread(&self) -> f64 {
        if self.speed_rpm_mean > 0.0 {
            (self.speed_rpm_max - self.speed_rpm_min) / self.speed_rpm_mean
        } else {
            0.0
        }
    }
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
    /// Order cuts and Campbell maps, when the speed of the recording or of a block varies by more
    /// than [`super::RUNUP_SPEED_VARIATION`] (and the analysis computes [`Products::All`]).
    #[serde(default)]
    pub run_up: Option<super::RunUp>,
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
