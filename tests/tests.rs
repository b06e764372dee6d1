//! Integration tests, compiled as one binary.

mod cli;
mod common;
mod dsp;
mod ingest;
mod model;
mod order;
mod synth;
