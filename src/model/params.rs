//! The validated hypoid gear-pair model [`GearModel`]: every parameter in SI units and inside its
//! physical range, with the derived mesh quantities (equivalent mass, damping coefficient, natural
//! frequencies, largest stable step) and the checked variants of a model (`with_…`). It is read
//! from a model file once (`params/file.rs`); mm, µm and rpm never travel further than that file.

use crate::error::ModelError;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

pub(crate) mod file;

/// How the directional rotation radii λp, λg are obtained from the geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RadiiMode {
    /// λ = r cos β cos αn with the spiral angles solved so that λg/λp = Z2/Z1 (the default).
    Projected,
    /// λ = the pitch radii of Table 1 (paper-literal).
    Pitch,
    /// λ given in the file (`lambda_pinion_mm`, `lambda_gear_mm`).
    Explicit,
}

/// Shape of the time-varying mesh stiffness k_m(t).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StiffnessForm {
    /// Pairs in contact switch between ⌊ε⌋ and ⌈ε⌉ with trapezoid ramps; mean k0.
    Rectangular,
    /// k0 (1 + α cos ωm t).
    Sine,
}

/// When the mesh damping acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DampingMode {
    /// At all times, as in the paper's Eq. 4.
    Always,
    /// Only while the teeth touch (|x| > b/2), smoothed by tanh.
    ContactOnly,
}

/// Where the load (gear-side) torque comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoadMode {
    /// Tg = Tp λg/λp at every instant: the mean mesh force balances.
    Balanced,
    /// Tg = a fixed torque (e.g. Table 1's 679 N·m), which in general does not balance Tp.
    Fixed,
}

/// Fixed-step integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta.
    Rk4,
    /// Fourth-order Runge–Kutta–Gill.
    Gill,
}

/// Composite transmission error e(t) = Σ a_n cos(n ωm t + φ_n), n = 1…N.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorProfile {
    /// Name of the profile in the model file (e.g. `worn`).
    pub name: String,
    /// Amplitudes a_n, m.
    pub amplitudes_m: Vec<f64>,
    /// Phases φ_n, rad.
    pub phases_rad: Vec<f64>,
}

/// Time-varying mesh stiffness parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stiffness {
    /// Mean mesh stiffness k0, N/m.
    pub k0_n_per_m: f64,
    /// Shape of k_m(t).
    pub form: StiffnessForm,
    /// Contact ratio ε (rectangular form), dimensionless.
    pub contact_ratio: f64,
    /// Ramp width as a fraction of the mesh period (rectangular form).
    pub ramp_fraction: f64,
    /// Relative amplitude α of the sine form.
    pub sine_alpha: f64,
}

impl Stiffness {
    /// Largest value k_m(t) reaches before shaft modulation, N/m.
    pub fn peak_n_per_m(&self) -> f64 {
        match self.form {
            StiffnessForm::Rectangular => {
                self.k0_n_per_m * self.contact_ratio.ceil() / self.contact_ratio
            }
            StiffnessForm::Sine => self.k0_n_per_m * (1.0 + self.sine_alpha),
        }
    }
}

/// Mesh damping parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Damping {
    /// Damping ratio ζ of the mesh mode; c_m = 2 ζ √(k0 me).
    pub zeta: f64,
    /// When it acts.
    pub mode: DampingMode,
    /// Width of the tanh smoothing of contact-only damping, m.
    pub contact_smoothing_m: f64,
}

/// Optional shaft-order excitation terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct ShaftTerms {
    /// Input torque ripple β: Tp (1 + β sin 2Ωp t).
    pub torque_ripple_beta: f64,
    /// Pinion run-out amplitudes at 1× and 2× pinion speed, m (added to e(t)).
    pub runout_m: [f64; 2],
    /// Run-out phases, rad.
    pub runout_phase_rad: [f64; 2],
    /// Once-per-rev stiffness modulation γ: k_m (1 + γ cos Ωp t).
    pub stiffness_mod_gamma: f64,
}

impl ShaftTerms {
    /// Whether any term excites at shaft orders (then the forcing period is a pinion revolution).
    pub fn any(&self) -> bool {
        self.torque_ripple_beta != 0.0
            || self.runout_m.iter().any(|&r| r != 0.0)
            || self.stiffness_mod_gamma != 0.0
    }
}

/// A validated hypoid gear-pair model, all in SI units.
///
/// Its fields are private: a model comes from a model file ([`GearModel::load`],
/// [`GearModel::from_toml_str`]) and changes only through the checked `with_…` methods, so its
/// integration step stays inside the stability region of its mesh terms. The accessors are
/// named as the fields (the load mode is [`GearModel::load_mode`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GearModel {
    /// Name from the file.
    name: String,
    /// File it was read from (`<built-in>` when constructed in code).
    source: PathBuf,
    /// Pinion (driving) teeth Z1.
    z_pinion: u32,
    /// Gear (driven) teeth Z2.
    z_gear: u32,
    /// How λ was obtained.
    radii: RadiiMode,
    /// Pinion directional rotation radius λp, m.
    lambda_p_m: f64,
    /// Gear directional rotation radius λg, m.
    lambda_g_m: f64,
    /// Pinion spiral angle β1 (projected radii), rad.
    spiral_pinion_rad: Option<f64>,
    /// Gear spiral angle β2 (projected radii), rad.
    spiral_gear_rad: Option<f64>,
    /// Pinion moment of inertia Jp, kg·m².
    j_p_kg_m2: f64,
    /// Gear moment of inertia Jg, kg·m².
    j_g_kg_m2: f64,
    /// Mesh stiffness.
    stiffness: Stiffness,
    /// Mesh damping.
    damping: Damping,
    /// The error profile used by a run.
    error: ErrorProfile,
    /// Every error profile the file defines, by name.
    error_profiles: BTreeMap<String, ErrorProfile>,
    /// Total backlash b, m (dead zone ±b/2).
    backlash_m: f64,
    /// Load torque mode.
    load: LoadMode,
    /// Fixed load torque (used when `load` is `Fixed`), N·m.
    load_torque_nm: f64,
    /// Optional shaft-order terms.
    shaft_terms: ShaftTerms,
    /// Integration method.
    integrator: Integrator,
    /// Fixed integration step, s.
    step_s: f64,
    /// FNV-1a hash of the model file's bytes (0 when built in code): keys caches.
    file_hash: u64,
}

impl GearModel {
    /// Name from the file.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// File it was read from (`<built-in>` when constructed in code).
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// Pinion (driving) teeth Z1.
    pub fn z_pinion(&self) -> u32 {
        self.z_pinion
    }

    /// Gear (driven) teeth Z2.
    pub fn z_gear(&self) -> u32 {
        self.z_gear
    }

    /// How λ was obtained.
    pub fn radii(&self) -> RadiiMode {
        self.radii
    }

    /// Pinion directional rotation radius λp, m.
    pub fn lambda_p_m(&self) -> f64 {
        self.lambda_p_m
    }

    /// Gear directional rotation radius λg, m.
    pub fn lambda_g_m(&self) -> f64 {
        self.lambda_g_m
    }

    /// Pinion spiral angle β1 (projected radii), rad.
    pub fn spiral_pinion_rad(&self) -> Option<f64> {
        self.spiral_pinion_rad
    }

    /// Gear spiral angle β2 (projected radii), rad.
    pub fn spiral_gear_rad(&self) -> Option<f64> {
        self.spiral_gear_rad
    }

    /// Pinion moment of inertia Jp, kg·m².
    pub fn j_p_kg_m2(&self) -> f64 {
        self.j_p_kg_m2
    }

    /// Gear moment of inertia Jg, kg·m².
    pub fn j_g_kg_m2(&self) -> f64 {
        self.j_g_kg_m2
    }

    /// Mesh stiffness.
    pub fn stiffness(&self) -> &Stiffness {
        &self.stiffness
    }

    /// Mesh damping.
    pub fn damping(&self) -> &Damping {
        &self.damping
    }

    /// The error profile used by a run.
    pub fn error(&self) -> &ErrorProfile {
        &self.error
    }

    /// Every error profile the file defines, by name.
    pub fn error_profiles(&self) -> &BTreeMap<String, ErrorProfile> {
        &self.error_profiles
    }

    /// Total backlash b, m (dead zone ±b/2).
    pub fn backlash_m(&self) -> f64 {
        self.backlash_m
    }

    /// Load torque mode (the field `load`; [`GearModel::load`] reads a model file).
    pub fn load_mode(&self) -> LoadMode {
        self.load
    }

    /// Fixed load torque (used when the load mode is `Fixed`), N·m.
    pub fn load_torque_nm(&self) -> f64 {
        self.load_torque_nm
    }

    /// Optional shaft-order terms.
    pub fn shaft_terms(&self) -> &ShaftTerms {
        &self.shaft_terms
    }

    /// Integration method.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// Fixed integration step, s.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// FNV-1a hash of the model file's bytes (0 when built in code): keys caches.
    pub fn file_hash(&self) -> u64 {
        self.file_hash
    }
}

impl GearModel {
    /// Equivalent mass of the mesh mode me = 1/(λp²/Jp + λg²/Jg), kg.
    pub fn equivalent_mass_kg(&self) -> f64 {
        1.0 / (self.lambda_p_m.powi(2) / self.j_p_kg_m2 + self.lambda_g_m.powi(2) / self.j_g_kg_m2)
    }

    /// Mesh damping coefficient c_m = 2 ζ √(k0 me), N·s/m.
    pub fn damping_n_s_per_m(&self) -> f64 {
        2.0 * self.damping.zeta * (self.stiffness.k0_n_per_m * self.equivalent_mass_kg()).sqrt()
    }

    /// Mesh natural frequency √(k0/me)/2π at the mean stiffness, Hz.
    pub fn mesh_natural_hz(&self) -> f64 {
        (self.stiffness.k0_n_per_m / self.equivalent_mass_kg()).sqrt() / (2.0 * PI)
    }

    /// Mesh natural frequency at the peak stiffness (incl. once-per-rev modulation), Hz.
    pub fn peak_natural_hz(&self) -> f64 {
        let k = self.stiffness.peak_n_per_m() * (1.0 + self.shaft_terms.stiffness_mod_gamma);
        (k / self.equivalent_mass_kg()).sqrt() / (2.0 * PI)
    }

    /// Largest stable fixed step of RK4 (and RK-Gill, which has the same stability polynomial)
    /// for the damped mesh mode at peak stiffness, s.
    pub fn max_stable_step_s(&self) -> f64 {
        let wn = 2.0 * PI * self.peak_natural_hz();
        // Damping ratio at peak stiffness: c / (2 √(k me)).
        let zeta = self.damping.zeta
            * (self.stiffness.k0_n_per_m
                / (self.stiffness.peak_n_per_m() * (1.0 + self.shaft_terms.stiffness_mod_gamma)))
                .sqrt();
        crate::model::integrate::rk4_max_stable_step(wn, zeta.min(1.0))
    }

    /// Rejects a step outside RK4's stability region.
    ///
    /// # Errors
    /// [`ModelError::UnstableStep`] with the largest stable step.
    pub fn check_step(&self) -> Result<()> {
        self.check_step_in(Path::new("<overrides>"))
    }

    /// [`GearModel::check_step`] for a model read from `path` (named in the error).
    fn check_step_in(&self, path: &Path) -> Result<()> {
        let max = self.max_stable_step_s();
        if self.step_s.is_finite() && self.step_s > 0.0 && self.step_s < max {
            Ok(())
        } else {
            Err(Error::Model(ModelError::UnstableStep {
                path: path.to_path_buf(),
                step_us: self.step_s * 1e6,
                max_stable_us: max * 1e6,
                natural_hz: self.peak_natural_hz(),
            }))
        }
    }

    /// The same model with another total backlash, m.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] outside 0–10 mm.
    pub fn with_backlash_m(&self, backlash_m: f64) -> Result<GearModel> {
        crate::error::check_range("backlash_mm", backlash_m * 1e3, 0.0, 10.0, "mm")?;
        Ok(GearModel {
            backlash_m,
            ..self.clone()
        })
    }

    /// The same model with another error profile from the file.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] naming the defined profiles.
    pub fn with_error_profile(&self, name: &str) -> Result<GearModel> {
        let error =
            self.error_profiles
                .get(name)
                .cloned()
                .ok_or_else(|| Error::InvalidArgument {
                    name: "error-profile".into(),
                    value: name.into(),
                    allowed: format!(
                        "one of {}",
                        self.error_profiles
                            .keys()
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                })?;
        Ok(GearModel {
            error,
            ..self.clone()
        })
    }

    /// The same model with another integration step and method.
    ///
    /// # Errors
    /// [`ModelError::UnstableStep`] when the step is not stable.
    pub fn with_integrator(&self, integrator: Integrator, step_s: f64) -> Result<GearModel> {
        let m = GearModel {
            integrator,
            step_s,
            ..self.clone()
        };
        m.check_step()?;
        Ok(m)
    }

    /// The same model with another error profile (e.g. a file's profile scaled by wear).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] unless there is one phase per amplitude and at most 32
    /// harmonics (as in a model file).
    pub fn with_error(&self, error: ErrorProfile) -> Result<GearModel> {
        if error.amplitudes_m.len() != error.phases_rad.len() || error.amplitudes_m.len() > 32 {
            return Err(Error::InvalidArgument {
                name: format!("error profile {}", error.name),
                value: format!(
                    "{} phases for {} amplitudes",
                    error.phases_rad.len(),
                    error.amplitudes_m.len()
                ),
                allowed: "one phase per amplitude, at most 32 harmonics".into(),
            });
        }
        Ok(GearModel {
            error,
            ..self.clone()
        })
    }

    /// The same model with damping acting in another mode (the mode does not enter the stable
    /// step).
    pub fn with_damping_mode(&self, mode: DampingMode) -> GearModel {
        GearModel {
            damping: Damping {
                mode,
                ..self.damping
            },
            ..self.clone()
        }
    }

    /// The same model with another shape of the mesh stiffness k_m(t).
    ///
    /// # Errors
    /// As [`GearModel::with_dynamics`]: the rectangular form's contact ratio and ramp, and the
    /// step's stability at the new peak stiffness.
    pub fn with_stiffness_form(&self, form: StiffnessForm) -> Result<GearModel> {
        let stiffness = Stiffness {
            form,
            ..self.stiffness
        };
        self.with_dynamics(stiffness, self.damping, self.shaft_terms, self.step_s)
    }

    /// The same model with other shaft-order terms.
    ///
    /// # Errors
    /// [`ModelError::UnstableStep`] when the once-per-rev stiffness modulation leaves the step
    /// unstable.
    pub fn with_shaft_terms(&self, shaft_terms: ShaftTerms) -> Result<GearModel> {
        self.with_dynamics(self.stiffness, self.damping, shaft_terms, self.step_s)
    }

    /// The same model with other mesh stiffness, mesh damping, shaft-order terms and integration
    /// step — everything the largest stable step depends on — checked once, together. The values
    /// are taken as given (they come from a validated file: model, wear, signature settings);
    /// what is checked is what the model needs to hang together.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for the rectangular form with an integer contact ratio (constant
    /// stiffness) or a ramp longer than the shorter of the ⌈ε⌉- and ⌊ε⌋-pair intervals;
    /// [`ModelError::UnstableStep`] when the step is not stable.
    pub fn with_dynamics(
        &self,
        stiffness: Stiffness,
        damping: Damping,
        shaft_terms: ShaftTerms,
        step_s: f64,
    ) -> Result<GearModel> {
        if stiffness.form == StiffnessForm::Rectangular {
            let eps_c = stiffness.contact_ratio;
            if eps_c.fract() == 0.0 {
                return Err(Error::InvalidArgument {
                    name: "stiffness.contact_ratio".into(),
                    value: format!("{eps_c}"),
                    allowed: "a non-integer ratio for the rectangular form (an integer gives constant stiffness: use the sine form with sine_alpha = 0)".into(),
                });
            }
            let ramp_max = (eps_c.fract()).min(1.0 - eps_c.fract());
            if stiffness.ramp_fraction > ramp_max {
                return Err(Error::InvalidArgument {
                    name: "stiffness.ramp_fraction".into(),
                    value: format!("{}", stiffness.ramp_fraction),
                    allowed: format!(
                        "≤ {ramp_max:.3} (the shorter of the ⌈ε⌉- and ⌊ε⌋-pair intervals)"
                    ),
                });
            }
        }
        let m = GearModel {
            stiffness,
            damping,
            shaft_terms,
            step_s,
            ..self.clone()
        };
        m.check_step()?;
        Ok(m)
    }

    /// The same model with an integration step that need not be stable, for tests of the
    /// divergence guard.
    #[cfg(test)]
    pub(crate) fn with_step_unchecked(&self, step_s: f64) -> GearModel {
        GearModel {
            step_s,
            ..self.clone()
        }
    }
}
