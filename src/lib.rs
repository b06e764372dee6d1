//! # axlediag
//!
//! Drive-axle hypoid gear diagnosis for NVH and test engineers: bench recordings and signatures
//! simulated by the nonlinear hypoid-gear model of the paper go through the same analysis code.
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
pub(crate) mod files;
#[doc(hidden)]
pub mod fuzzing;
mod hash;
pub mod ingest;
pub mod model;
pub mod monitor;
pub mod paper;
pub mod progress;
pub mod report;

pub use error::{Error, Result};
