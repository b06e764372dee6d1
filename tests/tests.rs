//! Integration tests, compiled as one binary.

mod bad_inputs;
mod cli;
mod common;
mod diagnose;
mod dsp;
mod features;
mod fit;
mod formats;
mod fuzz_replay;
mod history;
mod hostile_files;
mod identify;
mod ingest;
mod mdf4;
mod model;
mod model_batch;
mod model_init;
mod monitor;
mod order;
mod paper;
mod peer_fixtures;
mod plant;
mod runup;
mod servers;
mod synth;
mod synth_analyze;
