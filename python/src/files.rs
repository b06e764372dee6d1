//! The model files a call uses: the path the caller gives, else the copy of the repository's
//! `models/` file built into the extension (the files the CLI falls back to, byte for byte, so
//! their content hashes — and the signature-library cache keys — are the same).

use std::path::{Path, PathBuf};

use axlediag::bench::Housing;
use axlediag::diagnose::{BUNDLED_CONFIG, LibraryContext, SignatureConfig};
use axlediag::identify::AxleModel;
use axlediag::model::{GearModel, WearModel};

const MODEL: &str = include_str!("../../models/hypoid-9x43.toml");
const HOUSING: &str = include_str!("../../models/housing-9x43.toml");
const WEAR: &str = include_str!("../../models/wear.toml");

/// The gear model at `path`, else the bundled `hypoid-9x43.toml`.
///
/// # Errors
/// The model file's load and validation errors, naming the file.
pub fn gear_model(path: Option<&Path>) -> axlediag::Result<GearModel> {
    match path {
        Some(p) => GearModel::load(p),
        None => GearModel::from_toml_str(MODEL, Path::new("<built-in hypoid-9x43.toml>")),
    }
}

/// The housing and sensor model at `path`, else the bundled `housing-9x43.toml`.
///
/// # Errors
/// As [`gear_model`].
pub fn housing(path: Option<&Path>) -> axlediag::Result<Housing> {
    match path {
        Some(p) => Housing::load(p),
        None => Housing::from_toml_str(HOUSING, Path::new("<built-in housing-9x43.toml>")),
    }
}

/// The wear mapping at `path`, else the bundled `wear.toml`.
///
/// # Errors
/// As [`gear_model`].
pub fn wear(path: Option<&Path>) -> axlediag::Result<WearModel> {
    match path {
        Some(p) => WearModel::load(p),
        None => WearModel::from_toml_str(WEAR, Path::new("<built-in wear.toml>")),
    }
}

/// The model, housing, wear and signature files of a diagnosis, and an axle's identified model.
#[derive(Debug, Clone, Default)]
pub struct LibraryFiles {
    /// Gear model file (`None`: bundled).
    pub model: Option<PathBuf>,
    /// Housing file (`None`: bundled).
    pub housing: Option<PathBuf>,
    /// Wear mapping (`None`: bundled).
    pub wear: Option<PathBuf>,
    /// Signature settings (`None`: bundled).
    pub signatures: Option<PathBuf>,
    /// The axle's identified model (`identify` writes it).
    pub axle: Option<PathBuf>,
}

impl LibraryFiles {
    /// The library context of these files.
    ///
    /// # Errors
    /// Each file's load and validation errors, naming the file.
    pub fn context(&self) -> axlediag::Result<LibraryContext> {
        Ok(LibraryContext {
            model: gear_model(self.model.as_deref())?,
            housing: housing(self.housing.as_deref())?,
            wear: wear(self.wear.as_deref())?,
            config: match &self.signatures {
                Some(p) => SignatureConfig::load(p)?,
                None => SignatureConfig::from_toml_str(
                    BUNDLED_CONFIG,
                    Path::new("<built-in signature.toml>"),
                )?,
            },
            axle: match &self.axle {
                Some(p) => Some(AxleModel::load(p)?),
                None => None,
            },
        })
    }
}
