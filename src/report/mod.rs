//! Outputs: plots (SVG + PNG with an embedded font), JSON and CSV writers.

pub mod figures;
pub mod plot;
pub mod write;
