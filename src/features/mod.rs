//! Recording → features: one [`Features`] value per recording and per block — the operating
//! point and, per channel, the vibration indicators that the diagnosis compares — and the
//! block-wise driver [`analyze_blocks`] that reads a recording of any length through a
//! [`crate::ingest::RecordingReader`].
//!
//! ## Conventions (stated once for every feature here)
//! - **Speed** is the pinion (input) shaft speed in rpm. With a tacho channel it comes from the
//!   pulse times ([`crate::dsp::tacho::analyze_tacho`]; a tacho on the gear shaft is converted with
//!   Z2/Z1). Without one it is estimated per block from the mesh family (harmonics and
//!   shaft sidebands) of the first accelerometer (or the first non-tacho channel) around the
//!   given hint, ±20 % ([`crate::dsp::mesh_family::speed_from_mesh_family`]), and flagged `speed_estimated: true`;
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
//! - **Statistics** ([`crate::dsp::stats::Stats`]) are population moments of the raw channel
//!   (two passes per cached chunk of 2048 samples, chunks merged — Pébay 2008); kurtosis is
//!   Pearson (normal = 3); `null` where undefined (zero variance, zero RMS).
//! - **Envelope**: the angle signal band-passed to orders Z1 ± max(Z1/2, 2.5) (clipped to the
//!   measurable range), Hilbert envelope (evaluated at 64 samples/rev when the angle grid is finer:
//!   exact samples of the analytic signal, see `ENVELOPE_SAMPLES_PER_REV` in `channel.rs`), Hann
//!   amplitude spectrum of the mean-removed envelope; the feature is its amplitude at pinion
//!   order 1 (channel unit).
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
//!
//! | file | owns |
//! |---|---|
//! | `schema.rs` | the feature schema: [`FeatureId`], one stable name per feature, labels, units, values |
//! | `types.rs` | the result and option types ([`Features`], [`ChannelFeatures`], [`Analysis`], [`FeatureOptions`], …) and the feature constants |
//! | `source.rs` | frame sources: a file read block by block, or a recording in memory |
//! | `speed.rs` | the pinion speed of a block (tacho, vibration estimate, hint) |
//! | `channel.rs` | one channel of a block: statistics, orders, envelope, TSA metrics, wavelet packets, Welch spectrum |
//! | `block.rs` | one block: speed, angle grid, channels in parallel |
//! | `regime.rs` | the smoothed torque track, regime runs, torque features |
//! | `runup.rs` | a sweep's order cuts and Campbell maps, block by block ([`RunUp`]) |
//! | `aggregate.rs` | blocks folded into the recording's features and mean spectra |
//! | `run.rs` | the block loop and the public entry points ([`analyze_blocks`], [`analyze_recording`], [`features_of`]) |
//!
//! The streaming moments the statistics come from are [`crate::dsp::stats`]'s.

mod aggregate;
mod block;
mod channel;
mod regime;
mod run;
mod runup;
mod schema;
mod source;
mod speed;
mod types;

pub use run::{
    analyze_blocks, analyze_blocks_for, analyze_recording, analyze_recording_for, features_of,
};
pub use runup::{
    ChannelCampbell, RUNUP_BIN_WIDTH_RPM, RUNUP_ORDERS, RUNUP_SPEED_VARIATION, RUNUP_WINDOW_REVS,
    RunUp,
};
pub(crate) use schema::constants_text;
pub use schema::{FeatureId, GearMetric, SPL_REFERENCE_PA, Unit, WAVELET_BANDS};
pub use types::{
    Analysis, BlockOptions, BlockRow, ChannelFeatures, ChannelOrderSpectrum, ChannelSpectrum,
    FeatureOptions, Features, GearFeatures, Kinematics, MAX_BLOCK_S, MIN_HOP_FRACTION,
    MIN_SAMPLES_PER_REV, OperatingPointFeatures, OrderFeature, Products, Regime, RegimeFractions,
    RegimeOptions, RegimeSegment, SPEED_RANGE_RPM, SPEED_SEARCH_FRACTION, SpeedSource, TEETH_RANGE,
    TorqueFeatures, WAVELET, WAVELET_LEVEL, WaveletBand, spectrum_frame_len,
};
