//! Integration tests, compiled as one binary.

mod common;
mod dsp;
mod features;
mod ingest;
mod model;
mod order;
