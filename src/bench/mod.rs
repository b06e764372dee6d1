//! The virtual test bench: the gear model of [`crate::model`] run through a housing, its sensors
//! and a DAQ into a bench recording with its ground truth, and the labelled data sets and
//! endurance runs built from such recordings.
//!
//! - `housing.rs`: the housing and sensor model and its file (`models/housing-*.toml`).
//! - `chain.rs`: the sensor chain at the model rate (drift warp, modes, delays, decimators).
//! - `tacho.rs`: the tachometer's jittered TTL pulse train.
//! - `synth.rs`: what to synthesize, the synthesis and its ground truth.
//! - `write.rs`: a synthesis written to disk (recording, sidecar, ground truth JSON).
//! - `dataset.rs`: a labelled data set from one spec file, with its manifest.
//! - `endurance.rs`: an endurance run, axles recorded while their wear grows.
//!
//! The chain's filters and decimators are generic signal processing, in `dsp/filter.rs`.

mod chain;
pub mod dataset;
pub mod endurance;
pub mod housing;
mod spool;
pub mod synth;
mod tacho;
pub mod write;

pub use housing::{
    Accelerometer, Housing, HousingMode, Microphone, SPEED_OF_SOUND_M_S, TachoSensor, TorqueInput,
    TorqueOutput,
};
pub use synth::{
    BENCH_RATE_HZ, ChannelTruth, GroundTruth, PhaseTruth, Rendered, SpeedDrift, SynthConfig,
    Synthesis, real_time_factor, synthesize, synthesize_batch, synthesize_schedule, synthesize_wav,
};
pub use write::{Sidecar, SynthFormat, WrittenFiles, truth_path_for};
