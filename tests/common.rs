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

/// `../shared/<rel>` beside the checkout, or None (the caller prints why it skips).
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = root().join("..").join("shared").join(rel);
    p.exists().then_some(p)
}

/// The model configured exactly as ../shared/reference/README.md lists.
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
