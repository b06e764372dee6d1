//! Outputs: plots (SVG + PNG with an embedded font), JSON and CSV writers, self-contained HTML pages.

pub mod diagnosis;
pub mod figures;
pub mod html;
pub mod plot;
pub mod write;
