//! The signature library's settings (`models/signature.toml`): wear grid, nuisance ranges, windows,
//! comparator tuning, baseline reference; loaded and validated once.

use crate::error::ModelError;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hash::fnv1a64;

// ---------------------------------------------------------------------------------------------
// Configuration (models/signature.toml)
// ---------------------------------------------------------------------------------------------

/// Uniform ranges of the nuisance parameters, each `[low, high]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Nuisance {
    /// Factor on the mesh stiffness k0.
    pub k0_factor: [f64; 2],
    /// Mesh damping ratio ζ.
    pub zeta: [f64; 2],
    /// Factor on the composite error amplitudes.
    pub error_factor: [f64; 2],
    /// Factor on the run-out amplitudes.
    pub runout_factor: [f64; 2],
    /// Factor on the once-per-rev stiffness modulation γ.
    pub gamma_factor: [f64; 2],
    /// Factor on each housing mode frequency.
    pub mode_frequency_factor: [f64; 2],
    /// Factor on each housing mode damping ratio.
    pub mode_damping_factor: [f64; 2],
    /// Factor on each sensor's mode gain.
    pub mode_gain_factor: [f64; 2],
    /// Factor on every sensor noise level.
    pub noise_factor: [f64; 2],
    /// Extra time spent in each phase before the next ramp, s.
    pub phase_extra_s: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SignatureFile {
    name: String,
    grid: GridFile,
    window: WindowFile,
    nuisance: Nuisance,
    compare: CompareFile,
    #[serde(default)]
    baseline: BaselineFile,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BaselineFile {
    backlash_mm: f64,
}

impl Default for BaselineFile {
    fn default() -> Self {
        BaselineFile { backlash_mm: 0.02 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFile {
    backlash_mm: Vec<f64>,
    realizations: usize,
    seed: u64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WindowFile {
    length_s: f64,
    skip_start_s: f64,
    step_us: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CompareFile {
    spread_floor: f64,
    shrinkage: f64,
    resolvable_accuracy: f64,
    min_confidence: f64,
    interval_mass: f64,
}

/// The validated library settings of `models/signature.toml`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SignatureConfig {
    /// Name from the file.
    pub name: String,
    /// File it was read from.
    pub source: PathBuf,
    /// Wear grid by total backlash, mm, increasing.
    pub grid_backlash_mm: Vec<f64>,
    /// Nuisance draws per wear level.
    pub realizations: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Compared length of each segment, s.
    pub window_s: f64,
    /// Start of a recording that is never compared, s (start-up transients).
    pub skip_start_s: f64,
    /// Integration step of the signatures, s.
    pub step_s: f64,
    /// Nuisance ranges.
    pub nuisance: Nuisance,
    /// Spread floor of a feature, natural-log units.
    pub spread_floor: f64,
    /// Shrinkage of the features' correlation toward the identity (0–1).
    pub shrinkage: f64,
    /// Leave-one-draw-out accuracy at which two classes count as resolvable.
    pub resolvable_accuracy: f64,
    /// Posterior mass a class needs to be the verdict.
    pub min_confidence: f64,
    /// Posterior mass of the reported backlash interval.
    pub interval_mass: f64,
    /// Wear level of a baseline recording (a known-good axle), mm.
    pub baseline_backlash_mm: f64,
    /// FNV-1a hash of the file's bytes.
    pub file_hash: u64,
}

/// The bundled signature settings (used when models/signature.toml is not in the working folder).
pub const BUNDLED_CONFIG: &str = include_str!("../../models/signature.toml");

impl SignatureConfig {
    /// Reads and validates a signature settings file.
    ///
    /// # Errors
    /// [`Error::Io`], [`ModelError::ModelSyntax`] for bad TOML or unknown keys, [`ModelError::ModelParam`]
    /// for a value out of range.
    pub fn load(path: &Path) -> Result<SignatureConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates settings text; `path` names it in errors.
    ///
    /// # Errors
    /// As [`SignatureConfig::load`], without the I/O error.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<SignatureConfig> {
        use crate::model::params::file::check as param;
        let f: SignatureFile = toml::from_str(text).map_err(|e| {
            Error::Model(ModelError::ModelSyntax {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })
        })?;
        let bad = |key: &str, value: String, allowed: &str| {
            Error::Model(ModelError::ModelParam {
                path: path.to_path_buf(),
                key: key.to_string(),
                value,
                allowed: allowed.to_string(),
            })
        };
        let g = &f.grid.backlash_mm;
        if g.len() < 3 {
            return Err(bad(
                "grid.backlash_mm",
                format!("{} levels", g.len()),
                "at least 3 wear levels",
            ));
        }
        for (i, &b) in g.iter().enumerate() {
            param(path, &format!("grid.backlash_mm[{i}]"), b, 1e-4, 10.0, "mm")?;
            if i > 0 && b <= g[i - 1] {
                return Err(bad(
                    &format!("grid.backlash_mm[{i}]"),
                    format!("{b}"),
                    "strictly increasing values",
                ));
            }
        }
        if !(2..=64).contains(&f.grid.realizations) {
            return Err(bad(
                "grid.realizations",
                f.grid.realizations.to_string(),
                "2 ≤ realizations ≤ 64 (the spread needs at least two draws)",
            ));
        }
        param(path, "window.length_s", f.window.length_s, 0.25, 60.0, "s")?;
        param(
            path,
            "window.skip_start_s",
            f.window.skip_start_s,
            0.0,
            10.0,
            "s",
        )?;
        param(path, "window.step_us", f.window.step_us, 0.5, 50.0, "µs")?;
        let n = &f.nuisance;
        for (key, r, lo, hi) in [
            ("k0_factor", n.k0_factor, 0.3, 2.0),
            ("zeta", n.zeta, 0.001, 0.5),
            ("error_factor", n.error_factor, 0.0, 10.0),
            ("runout_factor", n.runout_factor, 0.0, 10.0),
            ("gamma_factor", n.gamma_factor, 0.0, 10.0),
            ("mode_frequency_factor", n.mode_frequency_factor, 0.5, 2.0),
            ("mode_damping_factor", n.mode_damping_factor, 0.1, 10.0),
            ("mode_gain_factor", n.mode_gain_factor, 0.0, 10.0),
            ("noise_factor", n.noise_factor, 0.0, 100.0),
            ("phase_extra_s", n.phase_extra_s, 0.0, 60.0),
        ] {
            let k = format!("nuisance.{key}");
            param(path, &k, r[0], lo, hi, "")?;
            param(path, &k, r[1], r[0], hi, "")?;
        }
        let c = &f.compare;
        param(path, "compare.spread_floor", c.spread_floor, 1e-6, 10.0, "")?;
        param(path, "compare.shrinkage", c.shrinkage, 0.0, 1.0, "")?;
        param(
            path,
            "compare.resolvable_accuracy",
            c.resolvable_accuracy,
            0.5,
            1.0,
            "",
        )?;
        param(
            path,
            "compare.min_confidence",
            c.min_confidence,
            0.5,
            0.999,
            "",
        )?;
        param(
            path,
            "compare.interval_mass",
            c.interval_mass,
            0.5,
            0.999,
            "",
        )?;
        param(
            path,
            "baseline.backlash_mm",
            f.baseline.backlash_mm,
            1e-4,
            10.0,
            "mm",
        )?;
        Ok(SignatureConfig {
            name: f.name,
            source: path.to_path_buf(),
            grid_backlash_mm: f.grid.backlash_mm,
            realizations: f.grid.realizations,
            seed: f.grid.seed,
            window_s: f.window.length_s,
            skip_start_s: f.window.skip_start_s,
            step_s: f.window.step_us * 1e-6,
            nuisance: f.nuisance,
            spread_floor: c.spread_floor,
            shrinkage: c.shrinkage,
            resolvable_accuracy: c.resolvable_accuracy,
            min_confidence: c.min_confidence,
            interval_mass: c.interval_mass,
            baseline_backlash_mm: f.baseline.backlash_mm,
            file_hash: fnv1a64(text.as_bytes()),
        })
    }
}
