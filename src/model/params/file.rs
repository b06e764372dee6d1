//! The gear-pair model file (`models/hypoid-*.toml`): its TOML schema, in the file's units, and
//! its validation into a [`GearModel`] in SI units (mm, µm and rpm stop here); and the range
//! check every model-file loader shares (gear pair, housing, wear, signature settings).

use crate::error::ModelError;
use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::hash::fnv1a64;
use crate::model::params::{
    Damping, DampingMode, ErrorProfile, GearModel, Integrator, LoadMode, RadiiMode, ShaftTerms,
    Stiffness, StiffnessForm,
};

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

/// A model-file value inside the closed range [lo, hi], else [`ModelError::ModelParam`] naming the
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
        Err(Error::Model(ModelError::ModelParam {
            path: path.to_path_buf(),
            key: key.to_string(),
            value: crate::error::fmt_num(value),
            allowed: format!("{lo} ≤ value ≤ {hi} {unit}"),
        }))
    }
}

fn check_open_low(path: &Path, key: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && value > lo && value <= hi {
        Ok(value)
    } else {
        Err(Error::Model(ModelError::ModelParam {
            path: path.to_path_buf(),
            key: key.to_string(),
            value: crate::error::fmt_num(value),
            allowed: format!("{lo} < value ≤ {hi} {unit}"),
        }))
    }
}

/// Largest spiral angle |β| the projected radii accept, deg: beyond it cos β, and with it λ,
/// is too small for a gear that carries load.
pub(crate) const MAX_SPIRAL_DEG: f64 = 80.0;

/// The spiral angles (β1, β2) of the projected radii, rad, for a ratio Z2/Z1, pitch radii r1, r2
/// and an offset E > 0 (all lengths in the same unit): the offset angle ε = β1 − β2 = asin(E/r2)
/// and λg/λp = r2 cos β2 / (r1 cos β1) = Z2/Z1 give cos ε + tan β1 sin ε = (Z2/Z1)(r1/r2).
pub(crate) fn projected_spiral_angles_rad(ratio: f64, r1: f64, r2: f64, offset: f64) -> (f64, f64) {
    let eps = (offset / r2).asin();
    let b1 = ((ratio * r1 / r2 - eps.cos()) / eps.sin()).atan();
    (b1, b1 - eps)
}

impl GearModel {
    /// Reads and validates a model file.
    ///
    /// # Errors
    /// [`Error::Io`] when unreadable, [`ModelError::ModelSyntax`] for bad TOML or unknown keys,
    /// [`ModelError::ModelParam`] for a value outside its physical range, [`ModelError::UnstableStep`] when
    /// the integration step is outside RK4's stability region.
    pub fn load(path: &Path) -> Result<GearModel> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let text = String::from_utf8(bytes.clone()).map_err(|e| {
            Error::Model(ModelError::ModelSyntax {
                path: path.to_path_buf(),
                detail: format!("not UTF-8 text: {e}"),
            })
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
        let file: ModelFile = toml::from_str(text).map_err(|e| {
            Error::Model(ModelError::ModelSyntax {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })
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
                        None => Err(Error::Model(ModelError::ModelParam {
                            path: path.to_path_buf(),
                            key: key.to_string(),
                            value: "missing".into(),
                            allowed: "a radius in mm when geometry.radii = \"explicit\"".into(),
                        })),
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
                if offset <= 0.0 {
                    return Err(Error::Model(ModelError::ModelParam {
                        path: path.to_path_buf(),
                        key: "geometry.offset_mm".into(),
                        value: format!("{}", g.offset_mm),
                        allowed: "> 0 mm for radii = \"projected\" (use \"pitch\" or \"explicit\" for a zero-offset bevel pair)".into(),
                    }));
                }
                let (b1, b2) = projected_spiral_angles_rad(ratio, r1, r2, offset);
                let max = MAX_SPIRAL_DEG.to_radians();
                if !(b1 > 0.0 && b1 < max && b2.abs() < max) {
                    return Err(Error::Model(ModelError::ModelParam {
                        path: path.to_path_buf(),
                        key: "geometry.radii".into(),
                        value: "projected".into(),
                        allowed: format!(
                            "a geometry whose spiral angles solve to 0–80° (got β1 = {:.1}°, β2 = {:.1}°; check r1, r2, E, Z1, Z2)",
                            b1.to_degrees(),
                            b2.to_degrees()
                        ),
                    }));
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
            return Err(Error::Model(ModelError::ModelParam {
                path: path.to_path_buf(),
                key: "mesh.contact_ratio".into(),
                value: format!("{eps_c}"),
                allowed: "a non-integer ratio for the rectangular form (an integer gives constant stiffness: use stiffness_form = \"sine\" with sine_alpha = 0)".into(),
            }));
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
            return Err(Error::Model(ModelError::ModelParam {
                path: path.to_path_buf(),
                key: "mesh.ramp_fraction".into(),
                value: format!("{ramp}"),
                allowed: format!(
                    "≤ {ramp_max:.3} (the shorter of the ⌈ε⌉- and ⌊ε⌋-pair intervals)"
                ),
            }));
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
                return Err(Error::Model(ModelError::ModelParam {
                    path: path.to_path_buf(),
                    key: format!("{key}.phases_rad"),
                    value: format!(
                        "{} phases for {} amplitudes",
                        p.phases_rad.len(),
                        p.amplitudes_um.len()
                    ),
                    allowed: "one phase per amplitude, at most 32 harmonics".into(),
                }));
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
        let error = profiles.get(&f.error.profile).cloned().ok_or_else(|| {
            Error::Model(ModelError::ModelParam {
                path: path.to_path_buf(),
                key: "error.profile".into(),
                value: f.error.profile.clone(),
                allowed: format!(
                    "one of the profiles defined: {}",
                    profiles.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            })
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
                return Err(Error::Model(ModelError::ModelParam {
                    path: path.to_path_buf(),
                    key: "load.load_torque_nm".into(),
                    value: "missing".into(),
                    allowed: "a torque in N·m when load.mode = \"fixed\"".into(),
                }));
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
}
