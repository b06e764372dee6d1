use axlediag::ingest::{ReadOptions, read_recording};
use axlediag::model::GearModel;
use axlediag::model::synth::{Housing, SynthConfig, synthesize};
use axlediag::model::wear::WearModel;
use axlediag::signature::*;
use std::path::Path;
fn show(tag: &str, m: &Measured) {
    for s in &m.segments {
        let g = |k: &str| s.features.get(k).copied().unwrap_or(f64::NAN);
        println!(
            "{tag:10} {:?} {:.2}-{:.2} kurt {:.2} crest {:.2} p1 {:.2} {:.2} wp7 {:.2} fm4 {:.2}",
            s.regime,
            s.t_start_s,
            s.t_end_s,
            g("acc_pinion.kurtosis"),
            g("acc_pinion.crest"),
            g("acc_diff.pinion_2x/rms"),
            g("acc_pinion.er"),
            g("acc_ring.wp3_band7"),
            g("acc_pinion.fm4")
        );
    }
}
fn main() {
    let mut ctx = LibraryContext {
        model: GearModel::load(Path::new("models/hypoid-9x43.toml")).unwrap(),
        housing: Housing::load(Path::new("models/housing-9x43.toml")).unwrap(),
        wear: WearModel::load(Path::new("models/wear.toml")).unwrap(),
        config: SignatureConfig::load(Path::new("models/signature.toml")).unwrap(),
    };
    let file = "data/moderate_1311rpm_284nm_dcf.wav";
    let rec = read_recording(Path::new(file), &ReadOptions::default()).unwrap();
    let m = measure(&rec, &ctx.feature_options(), &ctx.config).unwrap();
    show("data", &m);
    show(
        "data+0.5",
        &measure(&slice(&rec, 0.5, 8.0), &ctx.feature_options(), &ctx.config).unwrap(),
    );
    let key = LibraryKey::for_recording(Path::new(file), &m, &ctx).unwrap();
    // exact data synthesis via synthesize
    let lvl = ctx.wear.level(None, Some(0.15)).unwrap();
    let mm = lvl.apply(&ctx.model, &ctx.wear.base_error_profile).unwrap();
    for seed in [102u64] {
        let s = synthesize(
            &mm,
            &ctx.housing,
            Some(&lvl),
            &SynthConfig {
                speed_rpm: 1311.0,
                torque_nm: 284.0,
                duration_s: 8.0,
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        show(
            &format!("resyn{seed}"),
            &measure(&s.recording, &ctx.feature_options(), &ctx.config).unwrap(),
        );
    }
    // a neutral draw
    let mut d = Draw::new(&ctx.config, &ctx.housing, 0);
    d.k0_factor = 1.0;
    d.zeta = 0.05;
    d.error_factor = 1.0;
    d.runout_factor = 1.0;
    d.gamma_factor = 1.0;
    d.noise_factor = 1.0;
    for v in d.mode_frequency_factor.iter_mut() {
        *v = 1.0
    }
    for v in d.mode_damping_factor.iter_mut() {
        *v = 1.0
    }
    for r in d.mode_gain_factor.iter_mut() {
        for v in r.iter_mut() {
            *v = 1.0
        }
    }
    for step in [5e-6, 10e-6] {
        ctx.config.step_s = step;
        let (r, _) = ctx.synthesize(&key, 0.15, &d, 0.0).unwrap();
        show(
            &format!("sig{}", step * 1e6),
            &measure(&r, &ctx.feature_options(), &ctx.config).unwrap(),
        );
    }
}
