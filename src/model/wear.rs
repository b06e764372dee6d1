//! Wear classes and what a wear level does to the gear model: backlash growth, profile-error
//! growth, stiffness loss and shaft-order modulation, read from
//! `models/wear.toml`.
//!
//! A wear level is one point of a path anchored at a representative point per class; between the
//! anchors every effect is interpolated linearly in backlash, so a backlash value alone names a
//! wear level ([`WearModel::effects_at_backlash_mm`]).
//!
//! | class | backlash b | rule |
//! |---|---|---|
//! | light | b ≤ 0.05 mm | `thresholds.light_max_backlash_mm` |
//! | moderate | 0.05 < b ≤ 0.3 mm | `thresholds.moderate_max_backlash_mm` |
//! | severe | b > 0.3 mm | |

use crate::error::ModelError;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::check_range;
use crate::error::{Error, Result};
use crate::hash::fnv1a64;
use crate::model::params::file::check as param;
use crate::model::params::{GearModel, ShaftTerms, Stiffness};

/// A wear class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WearClass {
    /// b ≤ 0.05 mm (default threshold).
    Light,
    /// 0.05 < b ≤ 0.3 mm.
    Moderate,
    /// b > 0.3 mm.
    Severe,
}

impl WearClass {
    /// Every class, mildest first.
    pub const ALL: [WearClass; 3] = [WearClass::Light, WearClass::Moderate, WearClass::Severe];

    /// The lowercase name (`light`, `moderate`, `severe`).
    pub fn as_str(self) -> &'static str {
        match self {
            WearClass::Light => "light",
            WearClass::Moderate => "moderate",
            WearClass::Severe => "severe",
        }
    }

    fn index(self) -> usize {
        match self {
            WearClass::Light => 0,
            WearClass::Moderate => 1,
            WearClass::Severe => 2,
        }
    }
}

impl std::fmt::Display for WearClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The effects of one wear level on the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WearEffects {
    /// Total backlash b, mm.
    pub backlash_mm: f64,
    /// Factor on the base error profile's amplitudes e_n, dimensionless.
    pub error_scale: f64,
    /// Factor on the mean mesh stiffness k0, dimensionless (≤ 1: stiffness loss).
    pub k0_factor: f64,
    /// Pinion run-out at 1× and 2× pinion speed, µm (along the line of action).
    pub runout_um: [f64; 2],
    /// Once-per-rev stiffness modulation γ, dimensionless.
    pub stiffness_mod_gamma: f64,
}

impl WearEffects {
    fn lerp(a: &WearEffects, b: &WearEffects, u: f64) -> WearEffects {
        let l = |x: f64, y: f64| x + u * (y - x);
        WearEffects {
            backlash_mm: l(a.backlash_mm, b.backlash_mm),
            error_scale: l(a.error_scale, b.error_scale),
            k0_factor: l(a.k0_factor, b.k0_factor),
            runout_um: [
                l(a.runout_um[0], b.runout_um[0]),
                l(a.runout_um[1], b.runout_um[1]),
            ],
            stiffness_mod_gamma: l(a.stiffness_mod_gamma, b.stiffness_mod_gamma),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WearFile {
    name: String,
    base_error_profile: String,
    thresholds: ThresholdsFile,
    range: RangeFile,
    class: ClassesFile,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdsFile {
    light_max_backlash_mm: f64,
    moderate_max_backlash_mm: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeFile {
    min_backlash_mm: f64,
    max_backlash_mm: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ClassesFile {
    light: WearEffects,
    moderate: WearEffects,
    severe: WearEffects,
}

/// The validated wear mapping of `models/wear.toml`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WearModel {
    /// Name from the file.
    pub name: String,
    /// File it was read from.
    pub source: PathBuf,
    /// Error profile of the gear model that `error_scale` multiplies (e.g. `worn`).
    pub base_error_profile: String,
    /// Largest backlash of the light class, mm.
    pub light_max_backlash_mm: f64,
    /// Largest backlash of the moderate class, mm.
    pub moderate_max_backlash_mm: f64,
    /// Smallest wear-level backlash accepted, mm.
    pub min_backlash_mm: f64,
    /// Largest wear-level backlash accepted, mm.
    pub max_backlash_mm: f64,
    /// Representative level of each class: light, moderate, severe.
    pub classes: [WearEffects; 3],
    /// FNV-1a hash of the file's bytes: keys caches.
    pub file_hash: u64,
}

/// A chosen wear level: the class asked for (if any), the class its backlash falls in, the effects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WearLevel {
    /// Class requested (`--wear`), if any.
    pub requested_class: Option<WearClass>,
    /// Class of the level's backlash by the thresholds: the label of a synthesized recording.
    pub class: WearClass,
    /// Effects applied to the model.
    pub effects: WearEffects,
}

impl WearModel {
    /// Reads and validates a wear file.
    ///
    /// # Errors
    /// [`Error::Io`] when unreadable, [`ModelError::ModelSyntax`] for bad TOML or unknown keys,
    /// [`ModelError::ModelParam`] for a value outside its range or a class anchor outside its class.
    pub fn load(path: &Path) -> Result<WearModel> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates wear TOML text; `path` is used in error messages.
    ///
    /// # Errors
    /// As [`WearModel::load`], without the I/O error.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<WearModel> {
        let f: WearFile = toml::from_str(text).map_err(|e| {
            Error::Model(ModelError::ModelSyntax {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })
        })?;
        let min_b = param(
            path,
            "range.min_backlash_mm",
            f.range.min_backlash_mm,
            0.0,
            10.0,
            "mm",
        )?;
        let max_b = param(
            path,
            "range.max_backlash_mm",
            f.range.max_backlash_mm,
            min_b,
            10.0,
            "mm",
        )?;
        let light_max = param(
            path,
            "thresholds.light_max_backlash_mm",
            f.thresholds.light_max_backlash_mm,
            min_b,
            max_b,
            "mm",
        )?;
        let moderate_max = param(
            path,
            "thresholds.moderate_max_backlash_mm",
            f.thresholds.moderate_max_backlash_mm,
            light_max,
            max_b,
            "mm",
        )?;
        let classes = [f.class.light, f.class.moderate, f.class.severe];
        let bounds = [
            (min_b, light_max),
            (light_max, moderate_max),
            (moderate_max, max_b),
        ];
        for (i, (c, (lo, hi))) in classes.iter().zip(bounds).enumerate() {
            let name = WearClass::ALL[i].as_str();
            let key = |k: &str| format!("class.{name}.{k}");
            param(path, &key("backlash_mm"), c.backlash_mm, lo, hi, "mm")?;
            if i > 0 && c.backlash_mm <= lo {
                return Err(Error::Model(ModelError::ModelParam {
                    path: path.to_path_buf(),
                    key: key("backlash_mm"),
                    value: format!("{}", c.backlash_mm),
                    allowed: format!("{lo} < value ≤ {hi} mm (inside the {name} class)"),
                }));
            }
            param(path, &key("error_scale"), c.error_scale, 0.0, 10.0, "")?;
            param(path, &key("k0_factor"), c.k0_factor, 0.3, 1.2, "")?;
            param(path, &key("runout_um[0]"), c.runout_um[0], 0.0, 200.0, "µm")?;
            param(path, &key("runout_um[1]"), c.runout_um[1], 0.0, 200.0, "µm")?;
            param(
                path,
                &key("stiffness_mod_gamma"),
                c.stiffness_mod_gamma,
                0.0,
                0.5,
                "",
            )?;
        }
        Ok(WearModel {
            name: f.name,
            source: path.to_path_buf(),
            base_error_profile: f.base_error_profile,
            light_max_backlash_mm: light_max,
            moderate_max_backlash_mm: moderate_max,
            min_backlash_mm: min_b,
            max_backlash_mm: max_b,
            classes,
            file_hash: fnv1a64(text.as_bytes()),
        })
    }

    /// The class of a total backlash `backlash_mm` (mm) by the thresholds.
    pub fn classify(&self, backlash_mm: f64) -> WearClass {
        if backlash_mm <= self.light_max_backlash_mm {
            WearClass::Light
        } else if backlash_mm <= self.moderate_max_backlash_mm {
            WearClass::Moderate
        } else {
            WearClass::Severe
        }
    }

    /// The backlash range (low, high] of a class, mm, within the file's range.
    pub fn class_range_mm(&self, class: WearClass) -> (f64, f64) {
        match class {
            WearClass::Light => (self.min_backlash_mm, self.light_max_backlash_mm),
            WearClass::Moderate => (self.light_max_backlash_mm, self.moderate_max_backlash_mm),
            WearClass::Severe => (self.moderate_max_backlash_mm, self.max_backlash_mm),
        }
    }

    /// The representative effects of a class.
    pub fn effects(&self, class: WearClass) -> WearEffects {
        self.classes[class.index()]
    }

    /// The effects at backlash `backlash_mm` (mm): linear between the class anchors, held constant
    /// (except the backlash itself) below the light and above the severe anchor.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] outside the file's backlash range.
    pub fn effects_at_backlash_mm(&self, backlash_mm: f64) -> Result<WearEffects> {
        check_range(
            "backlash_mm",
            backlash_mm,
            self.min_backlash_mm,
            self.max_backlash_mm,
            "mm (wear range)",
        )?;
        let a = &self.classes;
        let mut e = if backlash_mm <= a[0].backlash_mm {
            a[0]
        } else if backlash_mm >= a[2].backlash_mm {
            a[2]
        } else {
            let i = if backlash_mm <= a[1].backlash_mm {
                0
            } else {
                1
            };
            let u = (backlash_mm - a[i].backlash_mm) / (a[i + 1].backlash_mm - a[i].backlash_mm);
            WearEffects::lerp(&a[i], &a[i + 1], u)
        };
        e.backlash_mm = backlash_mm;
        Ok(e)
    }

    /// The wear level for `--wear` and/or `--backlash-mm`: the class's representative level, its
    /// backlash overridden when both are given; the interpolated level for a backlash alone; the
    /// moderate representative when neither is given.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a backlash outside the file's range.
    pub fn level(&self, class: Option<WearClass>, backlash_mm: Option<f64>) -> Result<WearLevel> {
        let effects = match (class, backlash_mm) {
            (Some(c), None) => self.effects(c),
            (Some(c), Some(b)) => {
                check_range(
                    "backlash_mm",
                    b,
                    self.min_backlash_mm,
                    self.max_backlash_mm,
                    "mm (wear range)",
                )?;
                WearEffects {
                    backlash_mm: b,
                    ..self.effects(c)
                }
            }
            (None, Some(b)) => self.effects_at_backlash_mm(b)?,
            (None, None) => self.effects(WearClass::Moderate),
        };
        Ok(WearLevel {
            requested_class: class,
            class: self.classify(effects.backlash_mm),
            effects,
        })
    }
}

impl WearLevel {
    /// The gear model at this wear level: backlash set, the base error profile (`base_profile`,
    /// falling back to the model's current one if the file lacks it) scaled, k0 scaled, run-out and
    /// once-per-rev stiffness modulation set (run-out phases kept from the model).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a backlash out of range, [`ModelError::UnstableStep`] when the
    /// stiffer (γ) model no longer suits the integration step.
    pub fn apply(&self, model: &GearModel, base_profile: &str) -> Result<GearModel> {
        let e = &self.effects;
        let m = model.with_backlash_m(e.backlash_mm * 1e-3)?;
        let mut profile = model
            .error_profiles()
            .get(base_profile)
            .cloned()
            .unwrap_or_else(|| model.error().clone());
        for a in &mut profile.amplitudes_m {
            *a *= e.error_scale;
        }
        profile.name = format!("{}×{}", profile.name, e.error_scale);
        let stiffness = Stiffness {
            k0_n_per_m: m.stiffness().k0_n_per_m * e.k0_factor,
            ..*m.stiffness()
        };
        let shaft_terms = ShaftTerms {
            runout_m: [e.runout_um[0] * 1e-6, e.runout_um[1] * 1e-6],
            stiffness_mod_gamma: e.stiffness_mod_gamma,
            ..*m.shaft_terms()
        };
        m.with_error(profile)?
            .with_dynamics(stiffness, *m.damping(), shaft_terms, m.step_s())
    }
}
