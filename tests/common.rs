//! Helpers shared by the integration tests.

use axlediag::GearModel;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The crate root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The paper's pair, as bundled.
pub fn paper_model() -> GearModel {
    GearModel::load(&root().join("models/hypoid-9x43.toml")).expect("bundled model loads")
}

/// Reference trajectories of Eq. 4 from an independent implementation: `$AXLEDIAG_REFERENCE`, else
/// a `shared/reference` folder beside the checkout; None when absent (the caller prints why it
/// skips).
pub fn reference_file(file: &str) -> Option<PathBuf> {
    data_dir("AXLEDIAG_REFERENCE", "reference")
        .map(|d| d.join(file))
        .filter(|p| p.exists())
}

/// Real recordings of public gearbox test rigs: `$AXLEDIAG_REALDATA/<set>`, else
/// `shared/realdata/<set>` beside the checkout; None when absent.
pub fn realdata(set: &str) -> Option<PathBuf> {
    data_dir("AXLEDIAG_REALDATA", "realdata")
        .map(|d| d.join(set))
        .filter(|p| p.is_dir())
}

/// `$var` when it is set, else `shared/<rel>` one or two folders above the checkout.
fn data_dir(var: &str, rel: &str) -> Option<PathBuf> {
    if let Some(d) = std::env::var_os(var) {
        return Some(PathBuf::from(d));
    }
    [
        root().join("..").join("shared"),
        root().join("../..").join("shared"),
    ]
    .into_iter()
    .map(|s| s.join(rel))
    .find(|p| p.is_dir())
}

/// The model configured exactly as the README of the reference trajectories lists.
pub fn reference_model(backlash_mm: f64) -> GearModel {
    let text = format!(
        r#"
name = "reference"
[geometry]
z_pinion = 9
z_gear = 43
pitch_radius_pinion_mm = 20.823
pitch_radius_gear_mm = 72.382
offset_mm = 30.0
normal_pressure_angle_deg = 20.0
radii = "explicit"
lambda_pinion_mm = 13.029
lambda_gear_mm = 62.248
[inertia]
j_pinion_kg_m2 = 0.0005
j_gear_kg_m2 = 0.0125
[mesh]
k0_n_per_m = 2.0e8
stiffness_form = "sine"
contact_ratio = 2.4
ramp_fraction = 0.05
sine_alpha = 0.15
[damping]
zeta = 0.05
mode = "always"
contact_smoothing_um = 1.0
[error]
profile = "ref"
[error.profiles.ref]
amplitudes_um = [24.0, 12.0, 8.0, 6.0]
phases_rad = [0.0, 0.7, 1.9, 4.1]
[backlash]
backlash_mm = {backlash_mm}
[load]
mode = "balanced"
[integrator]
method = "rk4"
step_us = 5.0
"#
    );
    GearModel::from_toml_str(&text, Path::new("<reference>")).expect("reference model is valid")
}

/// Runs the built `axlediag` binary with `args` in `cwd`.
pub fn axlediag(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("binary runs")
}

/// Its stdout and stderr, joined.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
