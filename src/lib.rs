//! # axlediag
//!
//! Drive-axle hypoid gear diagnosis for NVH and test engineers: bench recordings and signatures
//! simulated by the nonlinear hypoid-gear model of the paper go through the same analysis code.
//!
//! ## The front door
//! The types a user needs are re-exported here, so `use axlediag::{…}` is enough for the four
//! jobs: read a recording, compute its features, run the model (alone or through the virtual
//! bench), and diagnose a recording against a signature library.
//!
//! ```
//! use std::path::Path;
//! use axlediag::{FeatureOptions, GearModel, Housing, Kinematics, SynthConfig, features_of, synthesize};
//!
//! // The paper's gear pair and the paper bench's housing, from the bundled model files.
//! let model = GearModel::load(Path::new("models/hypoid-9x43.toml"))?;
//! let housing = Housing::load(Path::new("models/housing-9x43.toml"))?;
//! // Half a second at 2304 rpm under 153 N·m, recorded at 4 kHz by the virtual bench.
//! let cfg = SynthConfig { speed_rpm: 2304.0, torque_nm: 153.0, duration_s: 0.5, ..SynthConfig::default() };
//! let recording = synthesize(&model, &housing, None, &cfg)?.recording;
//! // The same feature code a bench recording goes through.
//! let kinematics = Kinematics { z_pinion: model.z_pinion(), z_gear: Some(model.z_gear()), pulses_per_rev: None };
//! let features = features_of(&recording, &FeatureOptions::new(kinematics))?;
//! let speed_rpm = features.operating_point.speed_rpm_mean;
//! assert!((speed_rpm - 2304.0).abs() < 5.0, "tacho speed {speed_rpm} rpm");
//! # Ok::<(), axlediag::Error>(())
//! ```
//!
//! ## Rooms
//! Dependencies point one way: ingest → dsp → features → model → bench → diagnose → monitor →
//! report; the command line is the binary's (`src/main.rs`, `src/cli/`), never the library's.
//!
//! | module | owns |
//! |---|---|
//! | [`ingest`] | recordings and channel maps; WAV and CSV readers over `io::Read`, writers |
//! | [`dsp`] | slices → numbers: windows, spectra, envelopes, filters, resampling, tacho, orders, TSA, wavelets |
//! | [`features`] | recording → features, per recording and per block, and the one feature schema |
//! | [`model`] | the gear dynamics of the paper (Eq. 1–4): validated parameters, mesh, integrators, runs, chaos, wear |
//! | [`bench`] | the virtual bench, model → recording: housing, sensors, tacho, synthesis, data sets, endurance |
//! | [`diagnose`] | signature libraries, the comparator, observability, posterior, verdict, baseline, model beside bench |
//! | [`monitor`] | a test line's history (SQLite), alarms, trends |
//! | [`report`] | presentation only: plots, JSON/CSV writers, HTML pages |
//! | [`paper`] | the paper's cases and claims |
//! | [`error`] | the crate [`Error`], one enum per layer under it |
//! | [`progress`] | progress callbacks for long computations |
//!
//! ## Conventions (stated once)
//! - SI units inside (m, s, N, N·m, kg·m², rad/s, m/s², Pa); names carry units wherever a value
//!   could be misread (`speed_rpm`, `backlash_mm`, `sample_rate_hz`). Gear data entered in mm is
//!   converted once, when a model file is loaded.
//! - Orders are relative to the pinion (input) shaft; mesh order = Z1; gear-shaft order = Z1/Z2.
//! - Spectra are one-sided and amplitude-calibrated (a sine of amplitude A peaks at A); PSDs are
//!   densities in unit²/Hz.
//! - Kurtosis is Pearson (normal = 3), population moments.
//! - The model's x is the dynamic transmission error λp θp − λg θg − e(t); b is the **total**
//!   backlash (dead zone ±b/2).

pub mod bench;
pub mod diagnose;
pub mod dsp;
pub mod error;
pub mod features;
pub mod files;
#[doc(hidden)]
pub mod fuzzing;
mod hash;
pub mod identify;
pub mod ingest;
pub mod model;
pub mod monitor;
pub mod paper;
pub mod progress;
pub mod report;

pub use bench::{GroundTruth, Housing, SynthConfig, Synthesis, synthesize, synthesize_schedule};
pub use diagnose::{
    Baseline, Comparison, DiagnoseOptions, Diagnosis, Library, LibraryContext, SignatureConfig,
    Verdict, compare_to_model, diagnose, diagnose_calibrated, diagnose_measured,
};
pub use error::{Error, Result};
pub use features::{
    Analysis, BlockOptions, FeatureId, FeatureOptions, Features, Kinematics, Regime,
    analyze_blocks, analyze_recording, features_of,
};
pub use ingest::{
    Channel, ChannelKind, ChannelMap, ReadOptions, Recording, RecordingReader, SensorRole,
    read_recording, read_recording_from,
};
pub use model::{
    CycleKind, GearModel, OperatingPoint, TorqueSchedule, Trajectory, WearClass, WearModel,
    simulate,
};
pub use monitor::Store;
pub use progress::Progress;
