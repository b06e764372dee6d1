//! Gear-pair model parameters: the TOML file format, its validation into SI units, and the
//! operating point (speed, torque schedule).
//!
//! A model file is read once into [`GearModel`], whose every field is in SI units and inside its
//! physical range; mm, µm and rpm never travel further than this file.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hash::fnv1a64;

// ---------------------------------------------------------------------------------------------
// File format (what the TOML says, in the file's units)
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    name: String,
    geometry: GeometryFile,
    inertia: InertiaFile,
    mesh: MeshFile,
    damping: DampingFile,
    error: ErrorFile,
    backlash: BacklashFile,
    load: LoadFile,
    #[serde(default)]
    shaft_terms: ShaftTermsFile,
    integrator: IntegratorFile,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct GeometryFile {
    z_pinion: u32,
    z_gear: u32,
    pitch_radius_pinion_mm: f64,
    pitch_radius_gear_mm: f64,
    offset_mm: f64,
    #[serde(default = "default_shaft_angle")]
    shaft_angle_deg: f64,
    #[serde(default)]
    module_mm: Option<f64>,
    #[serde(default)]
    face_width_pinion_mm: Option<f64>,
    #[serde(default)]
    face_width_gear_mm: Option<f64>,
    normal_pressure_angle_deg: f64,
    radii: RadiiMode,
    #[serde(default)]
    lambda_pinion_mm: Option<f64>,
    #[serde(default)]
    lambda_gear_mm: Option<f64>,
}

fn default_shaft_angle() -> f64 {
    90.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct InertiaFile {
    j_pinion_kg_m2: f64,
    j_gear_kg_m2: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshFile {
    k0_n_per_m: f64,
    stiffness_form: StiffnessForm,
    contact_ratio: f64,
    ramp_fraction: f64,
    sine_alpha: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct DampingFile {
    zeta: f64,
    mode: DampingMode,
    contact_smoothing_um: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ErrorFile {
    profile: String,
    profiles: BTreeMap<String, ErrorProfileFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ErrorProfileFile {
    amplitudes_um: Vec<f64>,
    phases_rad: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct BacklashFile {
    backlash_mm: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LoadFile {
    mode: LoadMode,
    #[serde(default)]
    load_torque_nm: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct ShaftTermsFile {
    #[serde(default)]
    torque_ripple_beta: f64,
    #[serde(default)]
    runout_um: [f64; 2],
    #[serde(default)]
    runout_phase_rad: [f64; 2],
    #[serde(default)]
    stiffness_mod_gamma: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct IntegratorFile {
    method: Integrator,
    step_us: f64,
}

// ---------------------------------------------------------------------------------------------
// Validated model (SI)
// ---------------------------------------------------------------------------------------------

/// How the directional rotation radii λp, λg are obtained from the geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RadiiMode {
    /// λ = r cos β cos αn with the spiral angles solved so that λg/λp = Z2/Z1 (DESIGN §6 default).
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
    /// Tg = Tp λg/λp at every instant: the mean mesh force balances (DESIGN §6).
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
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GearModel {
    /// Name from the file.
    pub name: String,
    /// File it was read from (`<built-in>` when constructed in code).
    pub source: PathBuf,
    /// Pinion (driving) teeth Z1.
    pub z_pinion: u32,
    /// Gear (driven) teeth Z2.
    pub z_gear: u32,
    /// How λ was obtained.
    pub radii: RadiiMode,
    /// Pinion directional rotation radius λp, m.
    pub lambda_p_m: f64,
    /// Gear directional rotation radius λg, m.
    pub lambda_g_m: f64,
    /// Pinion spiral angle β1 (projected radii), rad.
    pub spiral_pinion_rad: Option<f64>,
    /// Gear spiral angle β2 (projected radii), rad.
    pub spiral_gear_rad: Option<f64>,
    /// Pinion moment of inertia Jp, kg·m².
    pub j_p_kg_m2: f64,
    /// Gear moment of inertia Jg, kg·m².
    pub j_g_kg_m2: f64,
    /// Mesh stiffness.
    pub stiffness: Stiffness,
    /// Mesh damping.
    pub damping: Damping,
    /// The error profile used by a run.
    pub error: ErrorProfile,
    /// Every error profile the file defines, by name.
    pub error_profiles: BTreeMap<String, ErrorProfile>,
    /// Total backlash b, m (dead zone ±b/2).
    pub backlash_m: f64,
    /// Load torque mode.
    pub load: LoadMode,
    /// Fixed load torque (used when `load` is `Fixed`), N·m.
    pub load_torque_nm: f64,
    /// Optional shaft-order terms.
    pub shaft_terms: ShaftTerms,
    /// Integration method.
    pub integrator: Integrator,
    /// Fixed integration step, s.
    pub step_s: f64,
    /// FNV-1a hash of the model file's bytes (0 when built in code): keys caches.
    pub file_hash: u64,
}

/// A model-file value inside the closed range [lo, hi], else [`Error::ModelParam`] naming the
/// file, key, value and range. Shared by every model-file loader (gear pair, housing, wear).
pub(crate) fn check(
    path: &Path,
    key: &str,
    value: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(Error::ModelParam {
            path: path.to_path_buf(),
            key: key.to_string(),
            value: format!("{value}"),
            allowed: format!("{lo} ≤ value ≤ {hi} {unit}"),
        })
    }
}

fn check_open_low(path: &Path, key: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && value > lo && value <= hi {
        Ok(value)
    } else {
        Err(Error::ModelParam {
            path: path.to_path_buf(),
            key: key.to_string(),
            value: format!("{value}"),
            allowed: format!("{lo} < value ≤ {hi} {unit}"),
        })
    }
}

impl GearModel {
    /// Reads and validates a model file.
    ///
    /// # Errors
    /// [`Error::Io`] when unreadable, [`Error::ModelSyntax`] for bad TOML or unknown keys,
    /// [`Error::ModelParam`] for a value outside its physical range, [`Error::UnstableStep`] when
    /// the integration step is outside RK4's stability region.
    pub fn load(path: &Path) -> Result<GearModel> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let text = String::from_utf8(bytes.clone()).map_err(|e| Error::ModelSyntax {
            path: path.to_path_buf(),
            detail: format!("not UTF-8 text: {e}"),
        })?;
        let mut model = Self::from_toml_str(&text, path)?;
        model.file_hash = fnv1a64(&bytes);
        Ok(model)
    }

    /// Parses and validates model TOML text; `path` is used in error messages.
    ///
    /// # Errors
    /// As [`GearModel::load`], without the I/O error.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<GearModel> {
        let file: ModelFile = toml::from_str(text).map_err(|e| Error::ModelSyntax {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        let mut model = Self::from_file(file, path)?;
        model.file_hash = fnv1a64(text.as_bytes());
        Ok(model)
    }

    fn from_file(f: ModelFile, path: &Path) -> Result<GearModel> {
        let g = &f.geometry;
        let zp = check(
            path,
            "geometry.z_pinion",
            f64::from(g.z_pinion),
            3.0,
            200.0,
            "teeth",
        )? as u32;
        let zg = check(
            path,
            "geometry.z_gear",
            f64::from(g.z_gear),
            3.0,
            400.0,
            "teeth",
        )? as u32;
        let r1 = check_open_low(
            path,
            "geometry.pitch_radius_pinion_mm",
            g.pitch_radius_pinion_mm,
            0.0,
            1000.0,
            "mm",
        )? * 1e-3;
        let r2 = check_open_low(
            path,
            "geometry.pitch_radius_gear_mm",
            g.pitch_radius_gear_mm,
            0.0,
            2000.0,
            "mm",
        )? * 1e-3;
        let offset = check(
            path,
            "geometry.offset_mm",
            g.offset_mm,
            0.0,
            0.9 * r2 * 1e3,
            "mm (below 0.9 × r2)",
        )? * 1e-3;
        check(
            path,
            "geometry.shaft_angle_deg",
            g.shaft_angle_deg,
            1.0,
            179.0,
            "deg",
        )?;
        for (key, v) in [
            ("geometry.module_mm", g.module_mm),
            ("geometry.face_width_pinion_mm", g.face_width_pinion_mm),
            ("geometry.face_width_gear_mm", g.face_width_gear_mm),
        ] {
            if let Some(v) = v {
                check_open_low(path, key, v, 0.0, 1000.0, "mm")?;
            }
        }
        let alpha_n = check(
            path,
            "geometry.normal_pressure_angle_deg",
            g.normal_pressure_angle_deg,
            5.0,
            45.0,
            "deg",
        )?
        .to_radians();
        let ratio = f64::from(zg) / f64::from(zp);
        let (lambda_p, lambda_g, beta1, beta2) = match g.radii {
            RadiiMode::Pitch => (r1, r2, None, None),
            RadiiMode::Explicit => {
                let need = |key: &str, v: Option<f64>| -> Result<f64> {
                    match v {
                        Some(v) => Ok(check_open_low(path, key, v, 0.0, 2000.0, "mm")? * 1e-3),
                        None => Err(Error::ModelParam {
                            path: path.to_path_buf(),
                            key: key.to_string(),
                            value: "missing".into(),
                            allowed: "a radius in mm when geometry.radii = \"explicit\"".into(),
                        }),
                    }
                };
                (
                    need("geometry.lambda_pinion_mm", g.lambda_pinion_mm)?,
                    need("geometry.lambda_gear_mm", g.lambda_gear_mm)?,
                    None,
                    None,
                )
            }
            RadiiMode::Projected => {
                // Offset angle ε = β1 − β2 = asin(E/r2); λg/λp = r2 cos β2 / (r1 cos β1) = Z2/Z1
                // ⇒ cos ε + tan β1 sin ε = (Z2/Z1)(r1/r2).
                let eps = (offset / r2).asin();
                let target = ratio * r1 / r2;
                if eps <= 0.0 {
                    return Err(Error::ModelParam {
                        path: path.to_path_buf(),
                        key: "geometry.offset_mm".into(),
                        value: format!("{}", g.offset_mm),
                        allowed: "> 0 mm for radii = \"projected\" (use \"pitch\" or \"explicit\" for a zero-offset bevel pair)".into(),
                    });
                }
                let tan_b1 = (target - eps.cos()) / eps.sin();
                let b1 = tan_b1.atan();
                let b2 = b1 - eps;
                if !(b1 > 0.0 && b1 < 80f64.to_radians() && b2.abs() < 80f64.to_radians()) {
                    return Err(Error::ModelParam {
                        path: path.to_path_buf(),
                        key: "geometry.radii".into(),
                        value: "projected".into(),
                        allowed: format!(
                            "a geometry whose spiral angles solve to 0–80° (got β1 = {:.1}°, β2 = {:.1}°; check r1, r2, E, Z1, Z2)",
                            b1.to_degrees(),
                            b2.to_degrees()
                        ),
                    });
                }
                (
                    r1 * b1.cos() * alpha_n.cos(),
                    r2 * b2.cos() * alpha_n.cos(),
                    Some(b1),
                    Some(b2),
                )
            }
        };
        let jp = check(
            path,
            "inertia.j_pinion_kg_m2",
            f.inertia.j_pinion_kg_m2,
            1e-7,
            100.0,
            "kg·m²",
        )?;
        let jg = check(
            path,
            "inertia.j_gear_kg_m2",
            f.inertia.j_gear_kg_m2,
            1e-7,
            100.0,
            "kg·m²",
        )?;

        let m = &f.mesh;
        let k0 = check(path, "mesh.k0_n_per_m", m.k0_n_per_m, 1e6, 1e11, "N/m")?;
        let eps_c = check_open_low(path, "mesh.contact_ratio", m.contact_ratio, 1.0, 5.0, "")?;
        if m.stiffness_form == StiffnessForm::Rectangular && eps_c.fract() == 0.0 {
            return Err(Error::ModelParam {
                path: path.to_path_buf(),
                key: "mesh.contact_ratio".into(),
                value: format!("{eps_c}"),
                allowed: "a non-integer ratio for the rectangular form (an integer gives constant stiffness: use stiffness_form = \"sine\" with sine_alpha = 0)".into(),
            });
        }
        let ramp = check_open_low(
            path,
            "mesh.ramp_fraction",
            m.ramp_fraction,
            0.0,
            0.25,
            "of the mesh period",
        )?;
        let ramp_max = (eps_c.fract()).min(1.0 - eps_c.fract());
        if m.stiffness_form == StiffnessForm::Rectangular && ramp > ramp_max {
            return Err(Error::ModelParam {
                path: path.to_path_buf(),
                key: "mesh.ramp_fraction".into(),
                value: format!("{ramp}"),
                allowed: format!(
                    "≤ {ramp_max:.3} (the shorter of the ⌈ε⌉- and ⌊ε⌋-pair intervals)"
                ),
            });
        }
        let alpha = check(path, "mesh.sine_alpha", m.sine_alpha, 0.0, 0.9, "")?;
        let zeta = check(path, "damping.zeta", f.damping.zeta, 0.0, 1.0, "")?;
        let smooth = check_open_low(
            path,
            "damping.contact_smoothing_um",
            f.damping.contact_smoothing_um,
            0.0,
            100.0,
            "µm",
        )? * 1e-6;

        let mut profiles = BTreeMap::new();
        for (name, p) in &f.error.profiles {
            let key = format!("error.profiles.{name}");
            if p.amplitudes_um.len() != p.phases_rad.len() || p.amplitudes_um.len() > 32 {
                return Err(Error::ModelParam {
                    path: path.to_path_buf(),
                    key: format!("{key}.phases_rad"),
                    value: format!(
                        "{} phases for {} amplitudes",
                        p.phases_rad.len(),
                        p.amplitudes_um.len()
                    ),
                    allowed: "one phase per amplitude, at most 32 harmonics".into(),
                });
            }
            let mut amps = Vec::with_capacity(p.amplitudes_um.len());
            for (i, &a) in p.amplitudes_um.iter().enumerate() {
                amps.push(
                    check(
                        path,
                        &format!("{key}.amplitudes_um[{i}]"),
                        a,
                        0.0,
                        1000.0,
                        "µm",
                    )? * 1e-6,
                );
            }
            for (i, &ph) in p.phases_rad.iter().enumerate() {
                check(
                    path,
                    &format!("{key}.phases_rad[{i}]"),
                    ph,
                    -100.0,
                    100.0,
                    "rad",
                )?;
            }
            profiles.insert(
                name.clone(),
                ErrorProfile {
                    name: name.clone(),
                    amplitudes_m: amps,
                    phases_rad: p.phases_rad.clone(),
                },
            );
        }
        let error = profiles
            .get(&f.error.profile)
            .cloned()
            .ok_or_else(|| Error::ModelParam {
                path: path.to_path_buf(),
                key: "error.profile".into(),
                value: f.error.profile.clone(),
                allowed: format!(
                    "one of the profiles defined: {}",
                    profiles.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            })?;

        let backlash = check(
            path,
            "backlash.backlash_mm",
            f.backlash.backlash_mm,
            0.0,
            10.0,
            "mm",
        )? * 1e-3;
        let load_torque = match (f.load.mode, f.load.load_torque_nm) {
            (LoadMode::Fixed, None) => {
                return Err(Error::ModelParam {
                    path: path.to_path_buf(),
                    key: "load.load_torque_nm".into(),
                    value: "missing".into(),
                    allowed: "a torque in N·m when load.mode = \"fixed\"".into(),
                });
            }
            (_, Some(t)) => check(path, "load.load_torque_nm", t, -1e5, 1e5, "N·m")?,
            (_, None) => 0.0,
        };
        let s = &f.shaft_terms;
        let shaft_terms = ShaftTerms {
            torque_ripple_beta: check(
                path,
                "shaft_terms.torque_ripple_beta",
                s.torque_ripple_beta,
                0.0,
                5.0,
                "",
            )?,
            runout_m: [
                check(
                    path,
                    "shaft_terms.runout_um[0]",
                    s.runout_um[0],
                    0.0,
                    1000.0,
                    "µm",
                )? * 1e-6,
                check(
                    path,
                    "shaft_terms.runout_um[1]",
                    s.runout_um[1],
                    0.0,
                    1000.0,
                    "µm",
                )? * 1e-6,
            ],
            runout_phase_rad: [
                check(
                    path,
                    "shaft_terms.runout_phase_rad[0]",
                    s.runout_phase_rad[0],
                    -100.0,
                    100.0,
                    "rad",
                )?,
                check(
                    path,
                    "shaft_terms.runout_phase_rad[1]",
                    s.runout_phase_rad[1],
                    -100.0,
                    100.0,
                    "rad",
                )?,
            ],
            stiffness_mod_gamma: check(
                path,
                "shaft_terms.stiffness_mod_gamma",
                s.stiffness_mod_gamma,
                0.0,
                0.5,
                "",
            )?,
        };
        let step_s = check_open_low(
            path,
            "integrator.step_us",
            f.integrator.step_us,
            0.0,
            10_000.0,
            "µs",
        )? * 1e-6;

        let model = GearModel {
            name: f.name,
            source: path.to_path_buf(),
            z_pinion: zp,
            z_gear: zg,
            radii: g.radii,
            lambda_p_m: lambda_p,
            lambda_g_m: lambda_g,
            spiral_pinion_rad: beta1,
            spiral_gear_rad: beta2,
            j_p_kg_m2: jp,
            j_g_kg_m2: jg,
            stiffness: Stiffness {
                k0_n_per_m: k0,
                form: m.stiffness_form,
                contact_ratio: eps_c,
                ramp_fraction: ramp,
                sine_alpha: alpha,
            },
            damping: Damping {
                zeta,
                mode: f.damping.mode,
                contact_smoothing_m: smooth,
            },
            error,
            error_profiles: profiles,
            backlash_m: backlash,
            load: f.load.mode,
            load_torque_nm: load_torque,
            shaft_terms,
            integrator: f.integrator.method,
            step_s,
            file_hash: 0,
        };
        model.check_step_in(path)?;
        Ok(model)
    }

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
    /// [`Error::UnstableStep`] with the largest stable step.
    pub fn check_step(&self) -> Result<()> {
        self.check_step_in(Path::new("<overrides>"))
    }

    /// [`GearModel::check_step`] for a model read from `path` (named in the error).
    fn check_step_in(&self, path: &Path) -> Result<()> {
        let max = self.max_stable_step_s();
        if self.step_s.is_finite() && self.step_s > 0.0 && self.step_s < max {
            Ok(())
        } else {
            Err(Error::UnstableStep {
                path: path.to_path_buf(),
                step_us: self.step_s * 1e6,
                max_stable_us: max * 1e6,
                natural_hz: self.peak_natural_hz(),
            })
        }
    }

    /// The same model with another total backlash, m.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] outside 0–10 mm.
    pub fn with_backlash_m(&self, backlash_m: f64) -> Result<GearModel> {
        arg_range("backlash_mm", backlash_m * 1e3, 0.0, 10.0, "mm")?;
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
    /// [`Error::UnstableStep`] when the step is not stable.
    pub fn with_integrator(&self, integrator: Integrator, step_s: f64) -> Result<GearModel> {
        let m = GearModel {
            integrator,
            step_s,
            ..self.clone()
        };
        m.check_step()?;
        Ok(m)
    }
}

/// Checks a CLI/API argument against a closed range.
///
/// # Errors
/// [`Error::InvalidArgument`] naming the argument, the value and the range.
pub fn arg_range(name: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(Error::InvalidArgument {
            name: name.to_string(),
            value: format!("{value}"),
            allowed: format!("{lo} ≤ {name} ≤ {hi} {unit}"),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Operating point and torque schedule
// ---------------------------------------------------------------------------------------------

/// Kind of a test-cycle phase, by the sign of the input torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhaseKind {
    /// Positive torque: the pinion drives (drive flank).
    Drive,
    /// Negative torque: the wheels drive the pinion (coast flank).
    Coast,
    /// Torque near zero: the teeth float inside the backlash.
    Float,
}

/// One phase of a torque schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TorquePhase {
    /// Kind of phase.
    pub kind: PhaseKind,
    /// Duration, s.
    pub duration_s: f64,
    /// Input torque during the phase, N·m.
    pub torque_nm: f64,
}

/// Input torque Tp as a function of time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum TorqueSchedule {
    /// Constant torque, N·m.
    Constant(f64),
    /// Phases in order, joined by raised-cosine ramps; the last phase holds after its end.
    Cycle {
        /// The phases.
        phases: Vec<TorquePhase>,
        /// Duration of each ramp between phases, s (centred on the boundary).
        transition_s: f64,
    },
}

/// Named test cycles for `--cycle`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CycleKind {
    /// Constant drive torque.
    Constant,
    /// Drive, then coast, then float, each a third of the run.
    DriveCoastFloat,
    /// Drive, then float, halves.
    DriveFloat,
    /// Drive, then coast, halves.
    DriveCoast,
}

/// Coast torque as a fraction of the drive torque: engine braking on a bench is typically
/// a third to a half of the drive torque (the loading motor back-drives the axle).
pub const COAST_TORQUE_FRACTION: f64 = -0.4;
/// Float torque as a fraction of the drive torque: the bench holds ≈ 0 N·m, with residual drag.
pub const FLOAT_TORQUE_FRACTION: f64 = 0.0;
/// Ramp between cycle phases, s: a dynamometer torque step takes ~0.1 s.
pub const CYCLE_TRANSITION_S: f64 = 0.1;

impl TorqueSchedule {
    /// The schedule of a named cycle over `duration_s` at drive torque `torque_nm`.
    pub fn named(kind: CycleKind, torque_nm: f64, duration_s: f64) -> TorqueSchedule {
        let drive = TorquePhase {
            kind: PhaseKind::Drive,
            duration_s: 0.0,
            torque_nm,
        };
        let coast = TorquePhase {
            kind: PhaseKind::Coast,
            duration_s: 0.0,
            torque_nm: torque_nm * COAST_TORQUE_FRACTION,
        };
        let float = TorquePhase {
            kind: PhaseKind::Float,
            duration_s: 0.0,
            torque_nm: torque_nm * FLOAT_TORQUE_FRACTION,
        };
        let phases: Vec<TorquePhase> = match kind {
            CycleKind::Constant => return TorqueSchedule::Constant(torque_nm),
            CycleKind::DriveCoastFloat => vec![drive, coast, float],
            CycleKind::DriveFloat => vec![drive, float],
            CycleKind::DriveCoast => vec![drive, coast],
        };
        let each = duration_s / phases.len() as f64;
        TorqueSchedule::Cycle {
            phases: phases
                .into_iter()
                .map(|p| TorquePhase {
                    duration_s: each,
                    ..p
                })
                .collect(),
            transition_s: CYCLE_TRANSITION_S.min(each / 4.0),
        }
    }

    /// Input torque at time t, N·m.
    #[inline]
    pub fn torque_nm(&self, t_s: f64) -> f64 {
        match self {
            TorqueSchedule::Constant(tq) => *tq,
            TorqueSchedule::Cycle {
                phases,
                transition_s,
            } => {
                let Some((i, start, _)) = locate_phase(phases, t_s) else {
                    return 0.0;
                };
                let n = phases.len();
                let p = &phases[i];
                let half = 0.5 * transition_s;
                let end = start + p.duration_s;
                // Each boundary between two phases is a raised-cosine ramp centred on it.
                if half > 0.0 && i + 1 < n && t_s > end - half {
                    let next = &phases[i + 1];
                    let s = raised_cosine((t_s - (end - half)) / transition_s);
                    return p.torque_nm + s * (next.torque_nm - p.torque_nm);
                }
                if half > 0.0 && i > 0 && t_s < start + half {
                    let prev = &phases[i - 1];
                    let s = raised_cosine((t_s - (start - half)) / transition_s);
                    return prev.torque_nm + s * (p.torque_nm - prev.torque_nm);
                }
                p.torque_nm
            }
        }
    }

    /// Phase kind at time t (the phase whose interval holds t).
    pub fn phase_at(&self, t_s: f64) -> PhaseKind {
        match self {
            TorqueSchedule::Constant(tq) => kind_of_torque(*tq),
            TorqueSchedule::Cycle { phases, .. } => match locate_phase(phases, t_s) {
                Some((i, _, _)) => phases[i].kind,
                None => PhaseKind::Float,
            },
        }
    }

    /// Largest |torque| of the schedule, N·m.
    pub fn peak_abs_nm(&self) -> f64 {
        match self {
            TorqueSchedule::Constant(tq) => tq.abs(),
            TorqueSchedule::Cycle { phases, .. } => {
                phases.iter().map(|p| p.torque_nm.abs()).fold(0.0, f64::max)
            }
        }
    }
}

/// The phase holding t: (index, start time, cycle length), or None for an empty cycle. Times
/// after the cycle's end belong to the last phase.
fn locate_phase(phases: &[TorquePhase], t_s: f64) -> Option<(usize, f64, f64)> {
    let period: f64 = phases.iter().map(|p| p.duration_s).sum();
    if phases.is_empty() || period.is_nan() || period <= 0.0 {
        return None;
    }
    let mut start = 0.0;
    for (i, p) in phases.iter().enumerate() {
        if t_s < start + p.duration_s {
            return Some((i, start, period));
        }
        start += p.duration_s;
    }
    Some((
        phases.len() - 1,
        start - phases[phases.len() - 1].duration_s,
        period,
    ))
}

fn kind_of_torque(tq: f64) -> PhaseKind {
    if tq > 0.0 {
        PhaseKind::Drive
    } else if tq < 0.0 {
        PhaseKind::Coast
    } else {
        PhaseKind::Float
    }
}

/// 0 → 1 raised-cosine ramp for u in [0, 1] (clamped outside).
#[inline]
fn raised_cosine(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    0.5 - 0.5 * (PI * u).cos()
}

/// Where and how the pair runs: pinion speed and input torque schedule.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// Pinion (input) speed, rpm.
    pub speed_rpm: f64,
    /// Input torque schedule.
    pub torque: TorqueSchedule,
}

impl OperatingPoint {
    /// A constant-torque operating point.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a speed outside (0, 20000] rpm or |torque| > 1e5 N·m.
    pub fn constant(speed_rpm: f64, torque_nm: f64) -> Result<OperatingPoint> {
        Self::new(speed_rpm, TorqueSchedule::Constant(torque_nm))
    }

    /// An operating point with any schedule.
    ///
    /// # Errors
    /// As [`OperatingPoint::constant`].
    pub fn new(speed_rpm: f64, torque: TorqueSchedule) -> Result<OperatingPoint> {
        if !(speed_rpm.is_finite() && speed_rpm > 0.0 && speed_rpm <= 20_000.0) {
            return Err(Error::InvalidArgument {
                name: "speed-rpm".into(),
                value: format!("{speed_rpm}"),
                allowed: "0 < speed-rpm ≤ 20000 rpm".into(),
            });
        }
        arg_range("torque-nm", torque.peak_abs_nm(), 0.0, 1e5, "N·m")?;
        Ok(OperatingPoint { speed_rpm, torque })
    }

    /// Pinion angular speed Ωp, rad/s.
    pub fn pinion_rad_s(&self) -> f64 {
        self.speed_rpm * 2.0 * PI / 60.0
    }

    /// Pinion shaft frequency, Hz.
    pub fn pinion_hz(&self) -> f64 {
        self.speed_rpm / 60.0
    }
}
