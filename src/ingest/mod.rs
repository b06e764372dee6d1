//! Reading bench recordings: WAV, CSV, NI TDMS, universal (UFF 58) or ASAM MDF4 files plus a channel map, into a [`Recording`]
//! whose samples are in physical SI units.
//!
//! A raw value (what the DAQ stored: volts, picocoulombs, …) becomes a physical value by
//! `physical = raw / sensitivity`; for WAV the raw value is `normalized × full_scale`, where the
//! normalized sample is the integer code over 2^(bits−1) (or the float sample itself).
//! See [`channel_map`] for the sidecar TOML format and how a map is found.

pub mod channel_map;
pub mod csv;
pub(crate) mod file_channels;
pub mod mdf4;
pub mod recording;
pub(crate) mod serial;
pub mod tdms;
pub mod time;
pub mod uff58;
pub mod wav;

pub use self::csv::write_csv;
pub use recording::{
    ChannelFn, ReadOptions, RecordingInfo, RecordingReader, SAMPLE_RATE_RANGE_HZ,
    is_recording_file_name, layout_needs_sidecar, read_recording, read_recording_from,
    states_own_metadata,
};
pub use wav::{ReadSeek, WavFrameWriter, WavSampleFormat, write_wav};

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// What a channel measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChannelKind {
    /// Accelerometer, physical unit m/s².
    Acceleration,
    /// Torque sensor, physical unit N·m.
    Torque,
    /// Microphone, physical unit Pa.
    Sound,
    /// Tachometer (pulse train), physical unit V.
    Tacho,
}

impl ChannelKind {
    /// Every kind, in the order the sidecar documentation lists them.
    pub const ALL: [ChannelKind; 4] = [
        ChannelKind::Acceleration,
        ChannelKind::Torque,
        ChannelKind::Sound,
        ChannelKind::Tacho,
    ];

    /// The lowercase name used in sidecar files (`acceleration`, `torque`, `sound`, `tacho`).
    pub fn as_str(self) -> &'static str {
        match self {
            ChannelKind::Acceleration => "acceleration",
            ChannelKind::Torque => "torque",
            ChannelKind::Sound => "sound",
            ChannelKind::Tacho => "tacho",
        }
    }

    /// The physical unit a map uses when it gives none: `m/s^2`, `N*m`, `Pa`, `V`.
    pub fn default_unit(self) -> &'static str {
        match self {
            ChannelKind::Acceleration => "m/s^2",
            ChannelKind::Torque => "N*m",
            ChannelKind::Sound => "Pa",
            ChannelKind::Tacho => "V",
        }
    }

    /// Parses the lowercase sidecar name; `None` for anything else.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == name)
    }
}

impl std::fmt::Display for ChannelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which shaft a tachometer (or a shaft-mounted sensor) sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shaft {
    /// Pinion (input) shaft; orders are relative to it.
    Pinion,
    /// Gear (output, ring-gear) shaft.
    Gear,
}

impl Shaft {
    /// The lowercase name used in sidecar files (`pinion`, `gear`).
    pub fn as_str(self) -> &'static str {
        match self {
            Shaft::Pinion => "pinion",
            Shaft::Gear => "gear",
        }
    }
}

/// Where a sensor sits, in the terms of the model's housing and bench: what the comparator
/// matches a recording's channel to, whatever the bench calls it (`acc_z`, `AI0`, `Pinion Y`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorRole {
    /// Accelerometer on the pinion bearing housing (the model's `acc_pinion`).
    PinionBearing,
    /// Accelerometer on the ring-gear bearing housing (`acc_ring`).
    RingGearBearing,
    /// Accelerometer on the differential housing (`acc_diff`).
    Differential,
    /// Input (pinion) torque flange (`torque_in`).
    InputTorque,
    /// Left half-shaft torque (`torque_out_left`).
    OutputTorqueLeft,
    /// Right half-shaft torque (`torque_out_right`).
    OutputTorqueRight,
}

impl SensorRole {
    /// Every role, in the paper bench's channel order.
    pub const ALL: [SensorRole; 6] = [
        SensorRole::PinionBearing,
        SensorRole::RingGearBearing,
        SensorRole::Differential,
        SensorRole::InputTorque,
        SensorRole::OutputTorqueLeft,
        SensorRole::OutputTorqueRight,
    ];

    /// The name used in channel maps (`pinion_bearing`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            SensorRole::PinionBearing => "pinion_bearing",
            SensorRole::RingGearBearing => "ring_gear_bearing",
            SensorRole::Differential => "differential",
            SensorRole::InputTorque => "input_torque",
            SensorRole::OutputTorqueLeft => "output_torque_left",
            SensorRole::OutputTorqueRight => "output_torque_right",
        }
    }

    /// The channel the model's housing and bench know in this role (the paper bench's name).
    pub fn model_name(self) -> &'static str {
        match self {
            SensorRole::PinionBearing => "acc_pinion",
            SensorRole::RingGearBearing => "acc_ring",
            SensorRole::Differential => "acc_diff",
            SensorRole::InputTorque => "torque_in",
            SensorRole::OutputTorqueLeft => "torque_out_left",
            SensorRole::OutputTorqueRight => "torque_out_right",
        }
    }

    /// The kind of channel that can have this role.
    pub fn kind(self) -> ChannelKind {
        match self {
            SensorRole::PinionBearing | SensorRole::RingGearBearing | SensorRole::Differential => {
                ChannelKind::Acceleration
            }
            _ => ChannelKind::Torque,
        }
    }

    /// Parses a channel-map name; `None` for anything else.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.as_str() == name)
    }

    /// The role of a channel the model knows by `name` (`acc_pinion` → pinion bearing).
    pub fn of_model_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.model_name() == name)
    }
}

impl std::fmt::Display for SensorRole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Description of one channel: name, what it measures and how raw values map to physical units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelSpec {
    /// Unique channel name, e.g. `acc_pinion`.
    pub name: String,
    /// What the channel measures.
    pub kind: ChannelKind,
    /// Physical unit of the samples after scaling, e.g. `m/s^2`.
    pub unit: String,
    /// Raw units per physical unit (e.g. 10 pC/(m/s²) for a BZ1113, 0.0125 V/Pa for a B&K 4197); default 1.
    pub sensitivity: f64,
    /// Raw units at digital full scale (WAV only: normalized sample 1.0 ↔ `full_scale` raw units); default 1.
    pub full_scale: f64,
    /// Mounting position (free text, e.g. `pinion bearing, vertical`).
    pub position: Option<String>,
    /// Tachometer pulses per shaft revolution (required for tacho channels).
    pub pulses_per_rev: Option<u32>,
    /// Shaft seen by a tachometer.
    pub shaft: Option<Shaft>,
    /// The channel's name in the file, when the map renames it (CSV headers, TDMS, UFF); `None`
    /// means the file calls it `name`. WAV channels are matched by order and ignore it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Where the sensor sits in the model's terms (map key `role`); a channel named as the model
    /// names it (`acc_pinion`, `torque_in`, …) has that role without saying so.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub role: Option<SensorRole>,
}

impl ChannelSpec {
    /// A channel with unit sensitivity and full scale, no position, no tacho data.
    pub fn new(name: impl Into<String>, kind: ChannelKind, unit: impl Into<String>) -> Self {
        ChannelSpec {
            name: name.into(),
            kind,
            unit: unit.into(),
            sensitivity: 1.0,
            full_scale: 1.0,
            position: None,
            pulses_per_rev: None,
            shaft: None,
            source: None,
            role: None,
        }
    }

    /// The sensor's role: the map's `role`, else the role of a model name (`acc_ring`).
    pub fn role(&self) -> Option<SensorRole> {
        self.role.or_else(|| SensorRole::of_model_name(&self.name))
    }

    /// The name the model compares this channel under: its role's model name, else its own.
    pub fn model_name(&self) -> &str {
        match self.role {
            Some(r) => r.model_name(),
            None => &self.name,
        }
    }

    /// The name the file gives this channel: `source` when the map renames it, else `name`.
    pub fn file_name(&self) -> &str {
        self.source.as_deref().unwrap_or(&self.name)
    }
}

/// The channel that splits a run into drive, coast and float: the one in the input-torque role
/// (`torque_in`, or `role = "input_torque"`), else the first torque channel.
pub fn input_torque_index(specs: &[ChannelSpec]) -> Option<usize> {
    specs
        .iter()
        .position(|s| s.role() == Some(SensorRole::InputTorque))
        .or_else(|| specs.iter().position(|s| s.kind == ChannelKind::Torque))
}

/// A channel map: the sidecar `<stem>.toml` or `--channels map.toml` (format in [`channel_map`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelMap {
    /// Channels in file order (WAV) or matched by header name (CSV).
    pub channels: Vec<ChannelSpec>,
    /// Sample rate in Hz, for CSV files without a `time_s` column; checked against the file otherwise.
    pub sample_rate_hz: Option<f64>,
    /// Recording start time, RFC 3339 (e.g. `2024-05-01T08:30:00Z`).
    pub start_time: Option<String>,
    /// Serial number of the axle under test.
    pub axle_serial: Option<String>,
    /// Channels (other than tachos) whose sensitivity the map file did not state, so 1 was used:
    /// a reading in raw units, which the readers of WAV and CSV warn about.
    #[serde(skip)]
    pub unstated_sensitivity: Vec<String>,
}

/// Where a recording's channel layout came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub enum LayoutSource {
    /// The sidecar `<stem>.toml` beside the recording.
    Sidecar(PathBuf),
    /// A map given explicitly (`--channels`).
    Explicit(PathBuf),
    /// No map: the paper's 11-channel bench layout was assumed (the caller should say so).
    AssumedPaperBench,
    /// No map: CSV header names were used, kinds guessed from name prefixes, sensitivity 1 (assumed).
    HeaderNames,
    /// No map: the file's own channel names, units and rate (TDMS, UFF), kinds guessed from the
    /// name prefixes or the units, sensitivity 1 (assumed).
    FileNames,
    /// No map, and no 11-channel bench nor a name that says a kind: every channel read as an
    /// accelerometer in the file's own units (WAV `acc_1`, `acc_2`, … normalized to ±1; CSV its
    /// header names), sensitivity 1, no role (assumed).
    AssumedAccelerometers,
}

impl LayoutSource {
    /// True when the layout was guessed rather than read from a map.
    pub fn is_assumed(&self) -> bool {
        matches!(
            self,
            LayoutSource::AssumedPaperBench
                | LayoutSource::HeaderNames
                | LayoutSource::FileNames
                | LayoutSource::AssumedAccelerometers
        )
    }
}

/// One channel of a recording: its description and its samples in physical units.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// Channel description.
    pub spec: ChannelSpec,
    /// Samples in the physical unit `spec.unit`, one per frame.
    pub samples: Vec<f64>,
}

/// A multi-channel recording with uniform sampling, in physical units.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// File the recording was read from (empty for synthesized recordings).
    pub source: PathBuf,
    /// Sample rate in Hz.
    pub sample_rate_hz: f64,
    /// Recording start time, RFC 3339, if known.
    pub start_time: Option<String>,
    /// Serial number of the axle under test, if known.
    pub axle_serial: Option<String>,
    /// Where the channel layout came from.
    pub layout: LayoutSource,
    /// Channels, all with the same number of samples.
    pub channels: Vec<Channel>,
}
