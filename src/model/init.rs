//! `model init`: a complete, commented gear-model file for any hypoid pair, from its tooth counts
//! and whatever geometry is known. Each value is *given*, *derived* from given values (its comment
//! shows the formula) or a *default* scaled from the paper's pair (Table 1, `hypoid-9x43`) with
//! its source; the stiffness, damping and error are estimates until `identify` measures them.
//!
//! | value | when not given |
//! |---|---|
//! | r2 (mean pitch radius) | from the big end: m Z2/2 or the ring-gear diameter/2, less (b2/2) sin δ2; else Table 1's 72.382 mm |
//! | b2 (gear face width) | Table 1's proportion b2 = 0.352 A_m of the mean cone distance (Gleason's F ≈ 0.3 A0) |
//! | E (offset) | Table 1's E/r2 = 30/72.382 |
//! | r1 | from β1 so that λg/λp = Z2/Z1: r1 = r2 (Z1/Z2) cos β2 / cos β1, β1 Table 1's 48.25° |
//! | Jp, Jg | Table 1's, scaled as discs of the same proportions: J ∝ r⁴ b2 |
//! | k0 | ISO 6336-1 c_γ ≈ 20 N/(mm·µm) × b2, projected by (λp/r1)², to 2 significant digits |

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result, check_range, fmt_num};
use crate::model::params::GearModel;
use crate::model::params::file::{MAX_SPIRAL_DEG, projected_spiral_angles_rad};

/// The paper's pair (Table 1, `models/hypoid-9x43.toml`): what every default is scaled from.
mod table1 {
    pub const Z_PINION: f64 = 9.0;
    pub const Z_GEAR: f64 = 43.0;
    pub const PITCH_RADIUS_PINION_MM: f64 = 20.823;
    pub const PITCH_RADIUS_GEAR_MM: f64 = 72.382;
    pub const OFFSET_MM: f64 = 30.0;
    pub const FACE_WIDTH_GEAR_MM: f64 = 26.0;
    pub const SHAFT_ANGLE_DEG: f64 = 90.0;
    pub const J_PINION_KG_M2: f64 = 0.0005;
    pub const J_GEAR_KG_M2: f64 = 0.0125;
}

/// ISO 6336-1 mesh stiffness per face width, c_γ ≈ 20 N/(mm·µm) = 2e7 N/m per mm of face width.
const C_GAMMA_N_PER_M_PER_MM: f64 = 2.0e7;
/// The usual hypoid drive-side normal pressure angle (Gleason), deg, as `hypoid-9x43` uses.
const NORMAL_PRESSURE_ANGLE_DEG: f64 = 20.0;

/// What `model init` is told about a gear pair: the tooth counts, and any geometry known.
/// Each `None` is derived where the given values allow it, else a default (module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelInit {
    /// Name of the model (default `hypoid-<Z1>x<Z2>`).
    pub name: Option<String>,
    /// Pinion (driving) teeth Z1, 3–200.
    pub z_pinion: u32,
    /// Gear (ring gear) teeth Z2, Z1–400.
    pub z_gear: u32,
    /// Pinion mean pitch radius r1, mm.
    pub pitch_radius_pinion_mm: Option<f64>,
    /// Gear mean pitch radius r2, mm.
    pub pitch_radius_gear_mm: Option<f64>,
    /// Ring-gear (big-end pitch) diameter, mm: gives r2 and the module.
    pub ring_gear_diameter_mm: Option<f64>,
    /// Big-end transverse module, mm: gives r2 when neither r2 nor the diameter is given.
    pub module_mm: Option<f64>,
    /// Hypoid offset E, mm (> 0).
    pub offset_mm: Option<f64>,
    /// Gear face width b2, mm.
    pub face_width_gear_mm: Option<f64>,
    /// Shaft angle Σ, deg.
    pub shaft_angle_deg: Option<f64>,
    /// Normal pressure angle αn, deg.
    pub normal_pressure_angle_deg: Option<f64>,
    /// Pinion mean spiral angle β1, deg: gives r1 when r1 is not given.
    pub spiral_angle_pinion_deg: Option<f64>,
    /// Pinion moment of inertia Jp, kg·m².
    pub j_pinion_kg_m2: Option<f64>,
    /// Gear moment of inertia Jg, kg·m².
    pub j_gear_kg_m2: Option<f64>,
}

/// Where a value of the generated file comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// Stated by the caller.
    Given,
    /// Computed from other values: the formula, with its numbers.
    Derived(String),
    /// Neither given nor derivable: the default and its source.
    Default(String),
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Origin::Given => write!(f, "given"),
            Origin::Derived(how) => write!(f, "derived: {how}"),
            Origin::Default(source) => write!(f, "default: {source}"),
        }
    }
}

/// A value of the generated file with its origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Sourced {
    /// The value as written, in the unit of its key.
    pub value: f64,
    /// Where it comes from.
    pub origin: Origin,
}

impl Sourced {
    fn given(value: f64) -> Sourced {
        Sourced {
            value,
            origin: Origin::Given,
        }
    }

    fn derived(value: f64, how: String) -> Sourced {
        Sourced {
            value,
            origin: Origin::Derived(how),
        }
    }

    fn default(value: f64, source: impl Into<String>) -> Sourced {
        Sourced {
            value,
            origin: Origin::Default(source.into()),
        }
    }
}

/// Every pair-dependent value `model init` writes, with its origin (the rest — damping, error
/// profiles, backlash, load, integrator — are `hypoid-9x43`'s).
#[derive(Debug, Clone, PartialEq)]
pub struct InitValues {
    /// Model name.
    pub name: String,
    /// Pinion teeth Z1.
    pub z_pinion: u32,
    /// Gear teeth Z2.
    pub z_gear: u32,
    /// Pinion mean pitch radius r1, mm.
    pub pitch_radius_pinion_mm: Sourced,
    /// Gear mean pitch radius r2, mm.
    pub pitch_radius_gear_mm: Sourced,
    /// Hypoid offset E, mm.
    pub offset_mm: Sourced,
    /// Shaft angle Σ, deg.
    pub shaft_angle_deg: Sourced,
    /// Big-end transverse module, mm.
    pub module_mm: Sourced,
    /// Gear face width b2, mm.
    pub face_width_gear_mm: Sourced,
    /// Normal pressure angle αn, deg.
    pub normal_pressure_angle_deg: Sourced,
    /// Pinion moment of inertia Jp, kg·m².
    pub j_pinion_kg_m2: Sourced,
    /// Gear moment of inertia Jg, kg·m².
    pub j_gear_kg_m2: Sourced,
    /// Mean mesh stiffness k0, N/m.
    pub k0_n_per_m: Sourced,
}

/// What to do when the output file exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Leave it and fail with an I/O error of kind `AlreadyExists`.
    Keep,
    /// Replace it.
    Replace,
}

/// `key = value`, its comment after it when the line stays within 100 characters, else wrapped
/// above it.
fn keyed(assignment: &str, comment: &str) -> String {
    let short = format!("{assignment:<33} # {comment}");
    if short.chars().count() <= 100 {
        return short;
    }
    let mut out = String::new();
    let mut current = String::from("#");
    for word in comment.split(' ') {
        if current.chars().count() + 1 + word.chars().count() > 100 {
            out.push_str(&current);
            out.push('\n');
            current = String::from("#");
        }
        current.push(' ');
        current.push_str(word);
    }
    format!("{out}{current}\n{assignment}")
}

/// `value` finite and in (0, hi], else [`Error::InvalidArgument`] naming `name`.
fn positive(name: &str, value: f64, hi: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && value > 0.0 && value <= hi {
        Ok(value)
    } else {
        Err(Error::InvalidArgument {
            name: name.into(),
            value: fmt_num(value),
            allowed: format!("0 < {name} ≤ {} {unit}", fmt_num(hi)),
        })
    }
}

/// A derived length rounded to 1 µm (finer than any gear drawing), mm, so the file reads cleanly.
fn round_um(mm: f64) -> f64 {
    (mm * 1e3).round() / 1e3
}

/// `v` rounded to `digits` significant digits.
fn round_sig(v: f64, digits: i32) -> f64 {
    let scale = 10f64.powi(digits - 1 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

/// Gear pitch angle δ2 of the equivalent bevel pair, rad: tan δ2 = sin Σ / (Z1/Z2 + cos Σ)
/// (a hypoid's is a few degrees smaller; it only sets the big end and the face-width default).
fn gear_pitch_angle_rad(z_pinion: f64, z_gear: f64, shaft_angle_deg: f64) -> f64 {
    let sigma = shaft_angle_deg.to_radians();
    sigma.sin().atan2(z_pinion / z_gear + sigma.cos())
}

/// Table 1's face width over its mean cone distance A_m = r2 / sin δ2 (0.352; Gleason's
/// F ≈ 0.3 A0 of the outer cone distance is 0.353 A_m).
fn face_width_per_mean_cone() -> f64 {
    let delta2 = gear_pitch_angle_rad(table1::Z_PINION, table1::Z_GEAR, table1::SHAFT_ANGLE_DEG);
    table1::FACE_WIDTH_GEAR_MM * delta2.sin() / table1::PITCH_RADIUS_GEAR_MM
}

/// The gear's values that depend on one another through the cone.
struct Gear {
    r2: Sourced,
    b2: Sourced,
    module_mm: Sourced,
}

/// The ISO 6336-1 mesh stiffness estimate k0, N/m, for face width `b2_mm`, pinion spiral angle
/// `beta1` and normal pressure angle `alpha_n` (rad): c_γ b2 along the line of action, seen through
/// the pinion's direction cosine λp/r1 = cos β1 cos αn on force and displacement alike, to 2
/// significant digits (c_γ itself scatters ±15 %). Table 1's 26 mm give 2.04e8 → its 2.0e8.
fn stiffness_estimate(b2_mm: f64, beta1: f64, alpha_n: f64) -> Sourced {
    let projection = (beta1.cos() * alpha_n.cos()).powi(2);
    let k_line = C_GAMMA_N_PER_M_PER_MM * b2_mm;
    Sourced::default(
        round_sig(k_line * projection, 2),
        format!(
            "the ISO 6336-1 estimate c_γ ≈ 20 N/(mm·µm) × b2 = {k_line:.3e} N/m along the line of action, × (λp/r1)² = (cos β1 cos αn)² = {projection:.4}, to 2 significant digits (c_γ scatters ±15 %)"
        ),
    )
}

impl ModelInit {
    /// A pair with `z_pinion` × `z_gear` teeth and nothing else known.
    pub fn new(z_pinion: u32, z_gear: u32) -> ModelInit {
        ModelInit {
            z_pinion,
            z_gear,
            ..ModelInit::default()
        }
    }

    /// Every pair-dependent value of the model file, given, derived or defaulted.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] naming the field (as in [`ModelInit`]), its value and the
    /// allowed range: teeth outside 3–200 (pinion) or Z1–400 (gear), a non-finite or non-positive
    /// length, angle or inertia, a ring-gear diameter or module together with another source of
    /// r2, a face width beyond half the cone, an offset beyond 0.9 r2, or a pinion radius or
    /// spiral angle whose spiral angles fall outside 0–80°.
    pub fn values(&self) -> Result<InitValues> {
        check_range("z_pinion", f64::from(self.z_pinion), 3.0, 200.0, "teeth")?;
        if !(self.z_pinion..=400).contains(&self.z_gear) {
            return Err(Error::InvalidArgument {
                name: "z_gear".into(),
                value: self.z_gear.to_string(),
                allowed: format!(
                    "{} ≤ z_gear ≤ 400 teeth (the pinion drives the ring gear down: Z2 ≥ Z1)",
                    self.z_pinion
                ),
            });
        }
        let (z1, z2) = (f64::from(self.z_pinion), f64::from(self.z_gear));
        let ratio = z2 / z1;
        let name = match &self.name {
            Some(n) if n.trim().is_empty() => {
                return Err(Error::InvalidArgument {
                    name: "name".into(),
                    value: format!("{n:?}"),
                    allowed: "a non-empty name".into(),
                });
            }
            Some(n) => n.clone(),
            None => format!("hypoid-{}x{}", self.z_pinion, self.z_gear),
        };

        let shaft_angle_deg = match self.shaft_angle_deg {
            Some(v) => Sourced::given(check_range("shaft_angle_deg", v, 1.0, 179.0, "deg")?),
            None => Sourced::default(table1::SHAFT_ANGLE_DEG, "Table 1 (a drive axle's)"),
        };
        let alpha_n_deg = match self.normal_pressure_angle_deg {
            Some(v) => Sourced::given(check_range(
                "normal_pressure_angle_deg",
                v,
                5.0,
                45.0,
                "deg",
            )?),
            None => Sourced::default(
                NORMAL_PRESSURE_ANGLE_DEG,
                "the usual hypoid drive-side value (Gleason), as hypoid-9x43",
            ),
        };
        let delta2 = gear_pitch_angle_rad(z1, z2, shaft_angle_deg.value);
        let Gear { r2, b2, module_mm } = self.gear(z2, delta2)?;
        let offset_mm = self.offset(&r2)?;
        let pitch_radius_pinion_mm = self.pinion_radius(ratio, &r2, &offset_mm)?;
        // The spiral angle of the radii as written, as the loader will solve it.
        let (beta1, _) = projected_spiral_angles_rad(
            ratio,
            pitch_radius_pinion_mm.value,
            r2.value,
            offset_mm.value,
        );
        let k0_n_per_m = stiffness_estimate(b2.value, beta1, alpha_n_deg.value.to_radians());
        let width_scale = b2.value / table1::FACE_WIDTH_GEAR_MM;
        let inertia = |key: &str, given: Option<f64>, j_ref: f64, r: f64, r_ref: f64| {
            Ok::<_, Error>(match given {
                Some(j) => Sourced::given(check_range(key, j, 1e-7, 100.0, "kg·m²")?),
                None => Sourced::default(
                    round_sig(j_ref * (r / r_ref).powi(4) * width_scale, 4),
                    format!(
                        "Table 1's {} kg·m² scaled as a disc of the same proportions, J ∝ r⁴ b2: × ({}/{})⁴ × ({}/26), 4 significant digits",
                        fmt_num(j_ref),
                        fmt_num(r),
                        fmt_num(r_ref),
                        fmt_num(b2.value)
                    ),
                ),
            })
        };
        let j_pinion_kg_m2 = inertia(
            "j_pinion_kg_m2",
            self.j_pinion_kg_m2,
            table1::J_PINION_KG_M2,
            pitch_radius_pinion_mm.value,
            table1::PITCH_RADIUS_PINION_MM,
        )?;
        let j_gear_kg_m2 = inertia(
            "j_gear_kg_m2",
            self.j_gear_kg_m2,
            table1::J_GEAR_KG_M2,
            r2.value,
            table1::PITCH_RADIUS_GEAR_MM,
        )?;

        Ok(InitValues {
            name,
            z_pinion: self.z_pinion,
            z_gear: self.z_gear,
            pitch_radius_pinion_mm,
            pitch_radius_gear_mm: r2,
            offset_mm,
            shaft_angle_deg,
            module_mm,
            face_width_gear_mm: b2,
            normal_pressure_angle_deg: alpha_n_deg,
            j_pinion_kg_m2,
            j_gear_kg_m2,
            k0_n_per_m,
        })
    }

    /// The gear's mean pitch radius, face width and module, from r2, the big end (ring-gear
    /// diameter or module) or Table 1; `delta2` its pitch angle, rad.
    fn gear(&self, z2: f64, delta2: f64) -> Result<Gear> {
        let (sin_d2, d2_deg) = (delta2.sin(), delta2.to_degrees());
        let kappa = face_width_per_mean_cone();
        let b2_given = match self.face_width_gear_mm {
            Some(v) => Some(positive("face_width_gear_mm", v, 1000.0, "mm")?),
            None => None,
        };
        let b2_default = |a_m: f64| {
            Sourced::default(
                round_um(kappa * a_m),
                format!(
                    "Table 1's proportion b2 = {kappa:.3} A_m of the mean cone distance A_m = {} mm (Gleason: F ≈ 0.3 A0)",
                    fmt_num(round_um(a_m))
                ),
            )
        };
        // A ring gear at most 4 m across: the module's bound follows from the teeth.
        let module_hi_mm = round_um(4000.0 / z2);

        // r2 is the mean pitch radius (Table 1: 72.382 mm against a big end m Z2/2 = 85.0 mm):
        // from the big end R2o it is R2o − (b2/2) sin δ2.
        let big_end = match (
            self.pitch_radius_gear_mm,
            self.ring_gear_diameter_mm,
            self.module_mm,
        ) {
            (Some(_), Some(d), _) | (None, Some(d), Some(_)) => {
                return Err(Error::InvalidArgument {
                    name: "ring_gear_diameter_mm".into(),
                    value: fmt_num(d),
                    allowed: "the ring-gear diameter alone: it sets r2 and the module, so leave out pitch_radius_gear_mm and module_mm".into(),
                });
            }
            (None, Some(d), None) => {
                let d = positive("ring_gear_diameter_mm", d, 4000.0, "mm")?;
                Some((
                    d / 2.0,
                    format!("ring-gear diameter/2 = {}", fmt_num(d / 2.0)),
                ))
            }
            (None, None, Some(m)) => {
                let m = positive("module_mm", m, module_hi_mm, "mm")?;
                Some((m * z2 / 2.0, format!("m Z2/2 = {}", fmt_num(m * z2 / 2.0))))
            }
            _ => None,
        };
        let (r2, b2, module_mm, a0) = match big_end {
            Some((r2o, how)) => {
                let a0 = r2o / sin_d2;
                // b2 = κ A_m with A_m = A0 − b2/2.
                let b2 = b2_given
                    .map(Sourced::given)
                    .unwrap_or_else(|| b2_default(a0 / (1.0 + kappa / 2.0)));
                let r2 = Sourced::derived(
                    round_um(r2o - 0.5 * b2.value * sin_d2),
                    format!(
                        "mean pitch radius r2 = R2o − (b2/2) sin δ2, R2o = {how} mm, δ2 = {d2_deg:.2}° (tan δ2 = sin Σ / (Z1/Z2 + cos Σ))"
                    ),
                );
                let module_mm = match self.module_mm {
                    Some(m) => Sourced::given(m),
                    None => Sourced::derived(
                        round_um(2.0 * r2o / z2),
                        "m = ring-gear diameter / Z2 (not used by Eq. 4)".into(),
                    ),
                };
                (r2, b2, module_mm, a0)
            }
            None => {
                let r2 = match self.pitch_radius_gear_mm {
                    Some(v) => Sourced::given(positive("pitch_radius_gear_mm", v, 2000.0, "mm")?),
                    None => Sourced::default(
                        table1::PITCH_RADIUS_GEAR_MM,
                        "Table 1 (a passenger-car axle's ring gear)",
                    ),
                };
                let a_m = r2.value / sin_d2;
                let b2 = b2_given
                    .map(Sourced::given)
                    .unwrap_or_else(|| b2_default(a_m));
                let r2o = r2.value + 0.5 * b2.value * sin_d2;
                let module_mm = match self.module_mm {
                    Some(m) => Sourced::given(positive("module_mm", m, module_hi_mm, "mm")?),
                    None => Sourced::derived(
                        round_um(2.0 * r2o / z2),
                        format!(
                            "m = 2 (r2 + (b2/2) sin δ2) / Z2, δ2 = {d2_deg:.2}° (not used by Eq. 4)"
                        ),
                    ),
                };
                let a0 = a_m + 0.5 * b2.value;
                (r2, b2, module_mm, a0)
            }
        };
        // Beyond half the cone the mean radius no longer stands for the tooth (and r2 → 0).
        if b2.value > 0.5 * a0 {
            return Err(Error::InvalidArgument {
                name: "face_width_gear_mm".into(),
                value: fmt_num(b2.value),
                allowed: format!(
                    "0 < face_width_gear_mm ≤ {} mm, half the outer cone distance A0 = {} mm (Gleason keeps it near 0.3 A0)",
                    fmt_num(round_um(0.5 * a0)),
                    fmt_num(round_um(a0))
                ),
            });
        }

        Ok(Gear { r2, b2, module_mm })
    }

    /// The hypoid offset E, mm: given (0 < E ≤ 0.9 r2, the loader's bound) or Table 1's E/r2.
    fn offset(&self, r2: &Sourced) -> Result<Sourced> {
        Ok(match self.offset_mm {
            Some(e) => {
                let hi = 0.9 * r2.value;
                if !(e.is_finite() && e > 0.0 && e <= hi) {
                    return Err(Error::InvalidArgument {
                        name: "offset_mm".into(),
                        value: fmt_num(e),
                        allowed: format!(
                            "0 < offset_mm ≤ 0.9 × r2 = {} mm (a zero-offset spiral bevel pair needs radii = \"pitch\" or \"explicit\", written by hand)",
                            fmt_num(round_um(hi))
                        ),
                    });
                }
                Sourced::given(e)
            }
            None => Sourced::default(
                round_um(r2.value * table1::OFFSET_MM / table1::PITCH_RADIUS_GEAR_MM),
                "Table 1's proportion E/r2 = 30/72.382 (offset angle 24.49°)",
            ),
        })
    }

    /// The pinion's mean pitch radius r1, mm: given (its spiral angle must solve to 0–80°), or
    /// derived from β1 so that λg/λp = Z2/Z1.
    fn pinion_radius(&self, ratio: f64, r2: &Sourced, offset_mm: &Sourced) -> Result<Sourced> {
        let eps = (offset_mm.value / r2.value).asin();
        let max_spiral = MAX_SPIRAL_DEG.to_radians();

        let r1 = match (self.pitch_radius_pinion_mm, self.spiral_angle_pinion_deg) {
            (Some(_), Some(b)) => {
                return Err(Error::InvalidArgument {
                    name: "spiral_angle_pinion_deg".into(),
                    value: fmt_num(b),
                    allowed: "only without pitch_radius_pinion_mm: r1 and the ratio set β1".into(),
                });
            }
            (Some(r1), None) => {
                // β1 must solve to 0–80° (the loader's limit): tan β1 = (u r1/r2 − cos ε)/sin ε.
                let lo = r2.value * eps.cos() / ratio;
                let hi = r2.value * (eps.cos() + max_spiral.tan() * eps.sin()) / ratio;
                if !(r1.is_finite() && r1 > lo && r1 < hi) {
                    return Err(Error::InvalidArgument {
                        name: "pitch_radius_pinion_mm".into(),
                        value: fmt_num(r1),
                        allowed: format!(
                            "{} < pitch_radius_pinion_mm < {} mm (a pinion spiral angle of 0–{MAX_SPIRAL_DEG}° for Z2/Z1 = {}, r2 = {} mm, E = {} mm)",
                            fmt_num(round_um(lo)),
                            fmt_num(round_um(hi)),
                            fmt_num((ratio * 1e4).round() / 1e4),
                            fmt_num(r2.value),
                            fmt_num(offset_mm.value)
                        ),
                    });
                }
                Sourced::given(r1)
            }
            (None, spiral) => {
                let (beta1, origin) = match spiral {
                    Some(b) => {
                        let lo = (eps.to_degrees() - MAX_SPIRAL_DEG).max(0.0);
                        if !(b.is_finite() && b > lo && b < MAX_SPIRAL_DEG) {
                            return Err(Error::InvalidArgument {
                                name: "spiral_angle_pinion_deg".into(),
                                value: fmt_num(b),
                                allowed: format!(
                                    "{} < spiral_angle_pinion_deg < {MAX_SPIRAL_DEG} deg",
                                    fmt_num(lo)
                                ),
                            });
                        }
                        (b.to_radians(), "given")
                    }
                    None => (
                        projected_spiral_angles_rad(
                            table1::Z_GEAR / table1::Z_PINION,
                            table1::PITCH_RADIUS_PINION_MM,
                            table1::PITCH_RADIUS_GEAR_MM,
                            table1::OFFSET_MM,
                        )
                        .0,
                        "default: the angle Table 1's pair solves to",
                    ),
                };
                let beta2 = beta1 - eps;
                Sourced::derived(
                    round_um(r2.value * beta2.cos() / (ratio * beta1.cos())),
                    format!(
                        "r1 = r2 (Z1/Z2) cos β2 / cos β1 (λg/λp = Z2/Z1), β1 = {:.2}° ({origin}), β2 = β1 − asin(E/r2) = {:.2}°",
                        beta1.to_degrees(),
                        beta2.to_degrees()
                    ),
                )
            }
        };
        positive("pitch_radius_pinion_mm", r1.value, 1000.0, "mm")?;
        Ok(r1)
    }

    /// The model file's text, checked to load ([`GearModel::from_toml_str`]).
    ///
    /// # Errors
    /// As [`ModelInit::values`]; the loader's errors for a derived value outside the model's
    /// ranges (e.g. an inertia below 1e-7 kg·m², an unstable 5 µs step).
    pub fn toml(&self) -> Result<String> {
        checked_toml(&self.values()?)
    }

    /// Writes the model file to `path` and reads it back with [`GearModel::load`]; a file that
    /// does not load is removed, never left behind.
    ///
    /// # Errors
    /// As [`ModelInit::toml`]; [`Error::Io`] for a file that cannot be written, or (kind
    /// `AlreadyExists`) one that exists with [`Existing::Keep`].
    pub fn write(&self, path: &Path, existing: Existing) -> Result<(InitValues, GearModel)> {
        let values = self.values()?;
        let text = checked_toml(&values)?;
        let mut open = std::fs::OpenOptions::new();
        open.write(true);
        match existing {
            // create_new: the check and the creation are one step, so nothing is overwritten.
            Existing::Keep => open.create_new(true),
            Existing::Replace => open.create(true).truncate(true),
        };
        let written = open
            .open(path)
            .and_then(|mut f| f.write_all(text.as_bytes()).and_then(|()| f.sync_all()));
        written.map_err(|e| Error::io(path, e))?;
        match GearModel::load(path) {
            Ok(model) => Ok((values, model)),
            Err(e) => {
                // The load error is what matters; a file that cannot be removed is a lesser one.
                std::fs::remove_file(path).ok();
                Err(e)
            }
        }
    }
}

/// The model file of `values`, checked to load: a derived or default value outside the model's
/// ranges is refused before anything is written.
fn checked_toml(values: &InitValues) -> Result<String> {
    let text = values.toml();
    GearModel::from_toml_str(&text, Path::new("<model init>"))?;
    Ok(text)
}

impl InitValues {
    /// The model file: these values, `hypoid-9x43`'s for the rest, each key with its origin.
    pub fn toml(&self) -> String {
        let line = |key: &str, symbol: &str, v: &Sourced| {
            let origin = match &v.origin {
                Origin::Given => format!("given: {symbol}"),
                other => format!("{symbol}, {other}"),
            };
            keyed(&format!("{key} = {:?}", v.value), &origin)
        };
        let k0 = keyed(
            &format!("k0_n_per_m = {:.1e}", self.k0_n_per_m.value),
            &format!("k0, {}", self.k0_n_per_m.origin),
        );
        format!(
            r#"# Gear-pair model written by `axlediag model init`. Each key says where its value comes from:
# given (stated when the file was written), derived (the formula, from given values) or default (its
# source: the paper's Table 1 pair in models/hypoid-9x43.toml, or a cited rule). The keys, their
# ranges and the physics: docs/model.md. Units are in the key names; mm and rpm are converted to SI
# once, when the file is loaded.
#
# Stiffness, damping and error below are estimates for a pair of this size, not this axle's. A
# calibration recording of the axle (a run-up under drive torque, then drive, coast, float;
# docs/identify.md) measures them, with their uncertainty, into an axle model file:
#   axlediag identify calibration.wav --model <this file> --out axles/<serial>.toml
#   axlediag diagnose run.wav --model <this file> --axle axles/<serial>.toml
name = {name}

[geometry]
z_pinion = {z1:<22} # given: Z1
z_gear = {z2:<24} # given: Z2
{r1}
{r2}
{offset}
{shaft}
{module}
# face_width_pinion_mm (b1) is optional and not used by Eq. 4.
{b2}
{alpha}
# "projected": λ = r cos β cos αn with β1 − β2 = asin(E/r2) and λg/λp = Z2/Z1, so the pair rolls at
# its real ratio (the loader solves β1, β2 from r1, r2 and E; docs/model.md); "pitch": λ = the
# pitch radii; "explicit": lambda_pinion_mm / lambda_gear_mm given here.
radii = "projected"

[inertia]
{jp}
{jg}

[mesh]
{k0}
# "rectangular": 2 ↔ 3 tooth pairs in contact (contact ratio 2.4, default: hypoid-9x43's), trapezoid
# ramps of 5 % of the mesh period so the stiffness stays Lipschitz; "sine": k0 (1 + alpha cos ωm t).
stiffness_form = "rectangular"
contact_ratio = 2.4
ramp_fraction = 0.05
sine_alpha = 0.15

[damping]
zeta = 0.05                       # default (hypoid-9x43): c_m = 2 ζ √(k0 me); typical 0.02–0.1
# "always": damping acts at all times, as in the paper's Eq. 4; "contact-only": only while teeth
# touch, smoothed with tanh over contact_smoothing_um so the vector field stays continuous.
mode = "always"
contact_smoothing_um = 1.0

# Composite transmission error e(t) = Σ e_n cos(n ωm t + φ_n); defaults: hypoid-9x43's profiles.
[error]
profile = "worn"                  # which of the profiles below a run uses unless told otherwise

[error.profiles.worn]
# hypoid-9x43's: e_n = 24 µm / n, n = 1…8 — a pair that "belongs to not a good product" (paper §6).
amplitudes_um = [24.0, 12.0, 8.0, 6.0, 4.8, 4.0, 3.428571, 3.0]
phases_rad = [0.0, 0.7, 1.9, 4.1, 2.3, 5.2, 0.9, 3.6]

[error.profiles.healthy]
# hypoid-9x43's: a good pair, ISO 1328 grade-6-like composite error: 3, 1, 0.5, 0.3 µm.
amplitudes_um = [3.0, 1.0, 0.5, 0.3]
phases_rad = [0.0, 0.7, 1.9, 4.1]

[backlash]
backlash_mm = 0.1                 # default (hypoid-9x43): total backlash b; Table 1 range 0.01–1.00 mm

[load]
# "balanced": Tg = Tp λg/λp, which balances the mean mesh force Tp/λp (docs/model.md); "fixed": Tg =
# load_torque_nm (does not balance in general: the pair spins up — allowed, with a warning).
mode = "balanced"

# Optional shaft-order terms (off): they give the shaft-order content seen at the bench (Fig. 19).
[shaft_terms]
torque_ripple_beta = 0.0          # Tp (1 + β sin 2Ωp t): engine firing order on the input
runout_um = [0.0, 0.0]            # pinion run-out at 1×, 2× pinion speed, added to e(t)
runout_phase_rad = [0.0, 1.2]
stiffness_mod_gamma = 0.0         # k_m(t) (1 + γ cos Ωp t): once-per-rev stiffness modulation

[integrator]
method = "rk4"                    # "rk4" (classical) or "gill" (Runge–Kutta–Gill)
step_us = 5.0                     # default (hypoid-9x43); the loader refuses a step RK4 cannot hold
"#,
            name = toml::Value::String(self.name.clone()),
            z1 = self.z_pinion,
            z2 = self.z_gear,
            r1 = line("pitch_radius_pinion_mm", "r1", &self.pitch_radius_pinion_mm),
            r2 = line("pitch_radius_gear_mm", "r2", &self.pitch_radius_gear_mm),
            offset = line("offset_mm", "E", &self.offset_mm),
            shaft = line("shaft_angle_deg", "Σ", &self.shaft_angle_deg),
            module = line(
                "module_mm",
                "big-end transverse module m_t",
                &self.module_mm
            ),
            b2 = line(
                "face_width_gear_mm",
                "b2 (sets the stiffness estimate)",
                &self.face_width_gear_mm
            ),
            alpha = line(
                "normal_pressure_angle_deg",
                "αn",
                &self.normal_pressure_angle_deg
            ),
            jp = line("j_pinion_kg_m2", "Jp", &self.j_pinion_kg_m2),
            jg = line("j_gear_kg_m2", "Jg", &self.j_gear_kg_m2),
        )
    }
}
