//! Presentation only: plots (SVG + PNG with an embedded font), JSON and CSV writers,
//! self-contained HTML pages. Everything here gets computed results and writes them.
//!
//! | file | owns |
//! |---|---|
//! | `analysis.rs` | what `analyze` writes for one recording |
//! | `compare.rs` | what `compare` writes: tables, JSON, report.html |
//! | `diagnosis.rs` | a diagnosis's report.html and its figures |
//! | `figures.rs` | the model's figures: time history, phase plane, 3-D trajectory, spectra |
//! | `html.rs` | self-contained HTML pages |
//! | `mdf4.rs` | spectra, order spectra and order cuts as ASAM MDF 4 (`analyze --export mdf4`) |
//! | `plot.rs` | line, scatter and bar plots (plotters, embedded font) |
//! | `runup.rs` | a sweep's figures: the Campbell map and the order cuts |
//! | `uff58.rs` | the spectra as universal-file datasets 58 (`analyze --export uff58`) |
//! | `write.rs` | JSON and CSV writers |

pub mod analysis;
pub mod compare;
pub mod diagnosis;
pub mod figures;
pub mod html;
pub mod mdf4;
pub mod plot;
pub mod runup;
pub mod uff58;
pub mod write;
