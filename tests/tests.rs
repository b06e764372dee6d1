//! Integration tests, compiled as one binary.

mod cli;
mod common;
mod dsp;
mod features;
mod ingest;
mod model;
mod order;
mod synth;
mod synth_analyze;
