//! `axlediag model`: gear-model files. `model init` writes a complete, commented model file for
//! any hypoid pair from its teeth and whatever geometry is known ([`axlediag::model::ModelInit`]
//! derives or defaults the rest), loads it back, and prints what it derived.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};

use axlediag::error::ModelError;
use axlediag::model::{Existing, GearModel, InitValues, ModelInit, Sourced};

/// Flags of `model`.
#[derive(Debug, Args)]
pub struct ModelCmdArgs {
    /// What to do with model files.
    #[command(subcommand)]
    pub command: ModelCommand,
}

/// Subcommands of `model`.
#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Write a model file for any hypoid pair from its teeth and the geometry known; the rest is
    /// derived or defaulted from the paper's pair, each key saying which.
    Init(InitArgs),
}

/// Flags of `model init`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct InitArgs {
    /// Pinion (driving) teeth Z1, 3–200.
    #[arg(long)]
    pub pinion_teeth: u32,
    /// Ring-gear teeth Z2, Z1–400.
    #[arg(long)]
    pub gear_teeth: u32,
    /// Pinion mean pitch radius r1, mm (default: derived from the ratio, the offset and the
    /// pinion spiral angle).
    #[arg(long)]
    pub pitch_radius_pinion_mm: Option<f64>,
    /// Ring-gear mean pitch radius r2, mm (default: from --ring-gear-diameter-mm or
    /// --module-mm, else Table 1's 72.382 mm).
    #[arg(long, conflicts_with = "ring_gear_diameter_mm")]
    pub pitch_radius_gear_mm: Option<f64>,
    /// Ring-gear (big-end pitch) diameter, mm: sets r2 and the module.
    #[arg(long, conflicts_with = "module_mm")]
    pub ring_gear_diameter_mm: Option<f64>,
    /// Big-end transverse module, mm.
    #[arg(long)]
    pub module_mm: Option<f64>,
    /// Hypoid offset E, mm (default: Table 1's E/r2).
    #[arg(long)]
    pub offset_mm: Option<f64>,
    /// Ring-gear face width b2, mm (default: Table 1's proportion of the cone distance).
    #[arg(long)]
    pub face_width_gear_mm: Option<f64>,
    /// Shaft angle Σ, deg (default 90).
    #[arg(long)]
    pub shaft_angle_deg: Option<f64>,
    /// Normal pressure angle αn, deg (default 20).
    #[arg(long)]
    pub normal_pressure_angle_deg: Option<f64>,
    /// Pinion mean spiral angle β1, deg, when r1 is not given (default: Table 1's 48.25°).
    #[arg(long, conflicts_with = "pitch_radius_pinion_mm")]
    pub spiral_angle_pinion_deg: Option<f64>,
    /// Pinion moment of inertia Jp, kg·m² (default: Table 1's, scaled by r1⁴ b2).
    #[arg(long)]
    pub j_pinion_kg_m2: Option<f64>,
    /// Ring-gear moment of inertia Jg, kg·m² (default: Table 1's, scaled by r2⁴ b2).
    #[arg(long)]
    pub j_gear_kg_m2: Option<f64>,
    /// Model name (default hypoid-<Z1>x<Z2>).
    #[arg(long)]
    pub name: Option<String>,
    /// Model file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the file if it exists.
    #[arg(long)]
    pub force: bool,
}

impl InitArgs {
    /// The library's inputs.
    fn init(&self) -> ModelInit {
        ModelInit {
            name: self.name.clone(),
            z_pinion: self.pinion_teeth,
            z_gear: self.gear_teeth,
            pitch_radius_pinion_mm: self.pitch_radius_pinion_mm,
            pitch_radius_gear_mm: self.pitch_radius_gear_mm,
            ring_gear_diameter_mm: self.ring_gear_diameter_mm,
            module_mm: self.module_mm,
            offset_mm: self.offset_mm,
            face_width_gear_mm: self.face_width_gear_mm,
            shaft_angle_deg: self.shaft_angle_deg,
            normal_pressure_angle_deg: self.normal_pressure_angle_deg,
            spiral_angle_pinion_deg: self.spiral_angle_pinion_deg,
            j_pinion_kg_m2: self.j_pinion_kg_m2,
            j_gear_kg_m2: self.j_gear_kg_m2,
        }
    }
}

/// The flag of each [`ModelInit`] field whose name differs from it by more than `--` and `-`.
const FLAG_OF_FIELD: &[(&str, &str)] = &[("z_pinion", "pinion-teeth"), ("z_gear", "gear-teeth")];

/// The `--flag` of a [`ModelInit`] field.
fn flag_of(field: &str) -> String {
    let flag = FLAG_OF_FIELD
        .iter()
        .find(|(f, _)| *f == field)
        .map_or_else(|| field.replace('_', "-"), |(_, flag)| (*flag).to_string());
    format!("--{flag}")
}

/// The library's error about a field, about its flag instead (every field the message names).
fn with_flags(e: axlediag::Error) -> axlediag::Error {
    match e {
        axlediag::Error::InvalidArgument {
            name,
            value,
            allowed,
        } => {
            // No field's name holds another's, so the order of the replacements does not matter.
            let allowed = FIELDS
                .iter()
                .fold(allowed, |text, f| text.replace(f, &flag_of(f)));
            axlediag::Error::InvalidArgument {
                name: flag_of(&name),
                value,
                allowed,
            }
        }
        other => other,
    }
}

/// Every field of [`ModelInit`] a message may name in its text (not `name`: a plain word).
const FIELDS: &[&str] = &[
    "z_pinion",
    "z_gear",
    "pitch_radius_pinion_mm",
    "pitch_radius_gear_mm",
    "ring_gear_diameter_mm",
    "module_mm",
    "offset_mm",
    "face_width_gear_mm",
    "shaft_angle_deg",
    "normal_pressure_angle_deg",
    "spiral_angle_pinion_deg",
    "j_pinion_kg_m2",
    "j_gear_kg_m2",
];

/// The field whose derived or default value the model refused (a given value is checked against
/// the same range before, and named by its flag).
fn refused_default(e: &axlediag::Error) -> Option<&'static str> {
    match e {
        axlediag::Error::Model(ModelError::ModelParam { key, .. }) => {
            let field = key.rsplit('.').next()?;
            FIELDS.iter().find(|f| **f == field).copied()
        }
        _ => None,
    }
}

/// Runs `model`.
///
/// # Errors
/// As [`run_init`].
pub fn run(a: &ModelCmdArgs) -> anyhow::Result<ExitCode> {
    match &a.command {
        ModelCommand::Init(i) => run_init(i),
    }
}

/// Runs `model init`: writes the file, loads it back, prints the summary.
///
/// # Errors
/// A bad value naming its flag; an existing file without `--force`; write and load errors.
pub fn run_init(a: &InitArgs) -> anyhow::Result<ExitCode> {
    let existing = if a.force {
        Existing::Replace
    } else {
        Existing::Keep
    };
    let (values, model) = match a.init().write(&a.out, existing) {
        Ok(v) => v,
        Err(axlediag::Error::Io { source, .. })
            if source.kind() == std::io::ErrorKind::AlreadyExists =>
        {
            anyhow::bail!(
                "model init: {} exists; --force replaces it",
                a.out.display()
            );
        }
        Err(e) => {
            if let Some(field) = refused_default(&e) {
                return Err(e).with_context(|| {
                    format!(
                        "model init: {} was not given and its default is outside the model's range; state it",
                        flag_of(field)
                    )
                });
            }
            // Every other error names its file or flag itself.
            return Err(with_flags(e)).context("model init");
        }
    };
    print_summary(&values, &model, &a.out);
    Ok(ExitCode::SUCCESS)
}

/// A length with where it came from, e.g. `34.152 mm (derived)`.
fn mm(v: &Sourced) -> String {
    let origin = match v.origin {
        axlediag::model::Origin::Given => "given",
        axlediag::model::Origin::Derived(_) => "derived",
        axlediag::model::Origin::Default(_) => "default",
    };
    format!("{} mm ({origin})", axlediag::error::fmt_num(v.value))
}

fn print_summary(v: &InitValues, m: &GearModel, out: &std::path::Path) {
    println!(
        "model init: {} — {}, {} × {} teeth (ratio {:.4})",
        out.display(),
        m.name(),
        m.z_pinion(),
        m.z_gear(),
        f64::from(m.z_gear()) / f64::from(m.z_pinion())
    );
    println!(
        "  pitch radii r1 {}, r2 {}; offset E {}; face width b2 {}",
        mm(&v.pitch_radius_pinion_mm),
        mm(&v.pitch_radius_gear_mm),
        mm(&v.offset_mm),
        mm(&v.face_width_gear_mm)
    );
    if let (Some(b1), Some(b2)) = (m.spiral_pinion_rad(), m.spiral_gear_rad()) {
        println!(
            "  spiral angles β1 {:.2}°, β2 {:.2}°; directional radii λp {:.3} mm, λg {:.3} mm",
            b1.to_degrees(),
            b2.to_degrees(),
            m.lambda_p_m() * 1e3,
            m.lambda_g_m() * 1e3
        );
    }
    println!(
        "  inertia Jp {} kg·m², Jg {} kg·m²; equivalent mass me {:.4} kg",
        axlediag::error::fmt_num(m.j_p_kg_m2()),
        axlediag::error::fmt_num(m.j_g_kg_m2()),
        m.equivalent_mass_kg()
    );
    println!(
        "  mesh frequency {:.2} Hz per 1000 rpm (Z1 × rpm / 60)",
        f64::from(m.z_pinion()) * 1000.0 / 60.0
    );
    println!(
        "  mesh stiffness k0 {:.1e} N/m (ISO 6336-1 estimate); mesh natural frequency {:.0} Hz (√(k0/me)/2π)",
        m.stiffness().k0_n_per_m,
        m.mesh_natural_hz()
    );
    println!(
        "  stiffness, damping and error are estimates: `axlediag identify <calibration recording> --model {}` measures them",
        out.display()
    );
}
