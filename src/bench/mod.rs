//! The virtual test bench: a gear model run through a housing, sensors and a DAQ into a
//! recording with its ground truth, and the data sets and endurance runs built from it.

pub mod dataset;
pub mod endurance;
pub mod synth;

pub use synth::{GroundTruth, Housing, SynthConfig, SynthFormat, Synthesis, synthesize};
