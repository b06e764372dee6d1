//! The batched synthesis of a signature library's wear levels against the one-by-one synthesis:
//! every channel of every level equal bit for bit (the batched integrator keeps the scalar one's
//! operations, and each level keeps its own sensor chain), for a group of four lanes and a
//! short group, and for models the batch cannot take (not on RK4), which run one by one.

use axlediag::Result;
use axlediag::bench::{GroundTruth, Rendered, SynthConfig, synthesize_batch, synthesize_schedule};
use axlediag::diagnose::{CODE_VERSION, Draw, LibraryContext, LibraryKey, SegmentPlan};
use axlediag::features::Regime;
use axlediag::ingest::Recording;
use axlediag::model::params::Integrator;
use axlediag::model::{PhaseKind, TorquePhase, TorqueSchedule};

use crate::common;

fn context() -> Result<LibraryContext> {
    LibraryContext::load_dir(&common::root().join("models"))
}

/// A short drive → coast → float signature key at the paper's 2304 rpm.
fn key(ctx: &LibraryContext) -> LibraryKey {
    let seg = |regime, torque_nm| SegmentPlan {
        regime,
        torque_nm,
        duration_s: 0.15,
    };
    LibraryKey {
        code_version: CODE_VERSION.get(),
        model_hash: ctx.model.file_hash(),
        housing_hash: ctx.housing.file_hash,
        wear_hash: ctx.wear.file_hash,
        config_hash: ctx.config.file_hash,
        sample_rate_hz: 4000.0,
        speed_rpm: 2305.0,
        segments: vec![
            seg(Regime::Drive, 153.0),
            seg(Regime::Coast, -61.0),
            seg(Regime::Float, 0.0),
        ],
        baseline_reference_mm: None,
        calibrated_by: None,
        axle_hash: None,
    }
}

fn assert_same_run(level: usize, a: &(Recording, GroundTruth), b: &(Recording, GroundTruth)) {
    assert_eq!(a.0.channels.len(), b.0.channels.len());
    for (ca, cb) in a.0.channels.iter().zip(&b.0.channels) {
        assert_eq!(
            ca.spec, cb.spec,
            "level {level}: channel {} spec",
            ca.spec.name
        );
        assert_eq!(ca.samples.len(), cb.samples.len());
        let differing = ca
            .samples
            .iter()
            .zip(&cb.samples)
            .filter(|(x, y)| x.to_bits() != y.to_bits())
            .count();
        assert_eq!(
            differing,
            0,
            "level {level}: channel {} differs in {differing} of {} samples",
            ca.spec.name,
            ca.samples.len()
        );
    }
    assert_eq!(
        a.1.phases, b.1.phases,
        "level {level}: phase contact statistics"
    );
    assert_eq!(a.1.channels, b.1.channels, "level {level}: channel scaling");
}

#[test]
fn wear_levels_synthesized_in_lock_step_equal_their_one_by_one_synthesis() -> Result<()> {
    let ctx = context()?;
    let key = key(&ctx);
    // Five levels: one full group of four lanes and a group of one; from no contact loss to
    // chatter on the coast flank.
    let levels = [0.01, 0.07, 0.22, 0.4, 1.0];
    let draw = Draw::new(&ctx.config, &ctx.housing, 2);
    let batched = ctx.synthesize_levels(&key, &levels, &draw)?;
    assert_eq!(batched.len(), levels.len());
    let mut separated = Vec::new();
    for (i, (&b, run)) in levels.iter().zip(&batched).enumerate() {
        let run = run.as_ref().map_err(|e| e.to_string()).expect("level runs");
        let one = ctx.synthesize(&key, b, &draw, 0.0)?;
        assert_same_run(i, run, &one);
        separated.push(one.1.phases[2].separated_fraction);
    }
    // The levels really differ (the lanes are not one run copied): the float phase separates
    // the teeth more at large backlash.
    assert!(
        separated[4] > separated[0],
        "float separation across the grid: {separated:?}"
    );
    Ok(())
}

#[test]
fn models_the_batch_cannot_take_are_synthesized_one_by_one() -> Result<()> {
    let ctx = context()?;
    let key = key(&ctx);
    let draw = Draw::new(&ctx.config, &ctx.housing, 0);
    let rk4 = draw.model(&ctx.model, &ctx.wear, 0.04, ctx.config.step_s)?;
    let gill = rk4.with_integrator(Integrator::Gill, rk4.step_s())?;
    let cfg = SynthConfig {
        speed_rpm: key.speed_rpm,
        torque_nm: 153.0,
        duration_s: 0.3,
        ..SynthConfig::default()
    };
    let schedule = TorqueSchedule::Cycle {
        phases: vec![
            TorquePhase {
                kind: PhaseKind::Drive,
                duration_s: 0.15,
                torque_nm: 153.0,
            },
            TorquePhase {
                kind: PhaseKind::Coast,
                duration_s: 0.15,
                torque_nm: -61.0,
            },
        ],
        transition_s: 0.02,
    };
    let models = [gill.clone(), rk4.clone()];
    let batched = synthesize_batch(&models, &ctx.housing, &cfg, &schedule, Rendered::Lean)?;
    for (i, (m, run)) in models.iter().zip(batched).enumerate() {
        let run = run?;
        let one = synthesize_schedule(m, &ctx.housing, None, &cfg, &schedule, Rendered::Lean)?;
        assert_same_run(i, &(run.recording, run.truth), &(one.recording, one.truth));
    }
    Ok(())
}

#[test]
fn runs_under_one_speed_profile_in_lock_step_equal_their_one_by_one_synthesis() -> Result<()> {
    // A calibration-like run-up (the identification's model runs): five draws of the gear
    // parameters with the bundled run-out, under one speed profile and one torque.
    let ctx = context()?;
    let models = (0..5)
        .map(|r| {
            let draw = Draw::new(&ctx.config, &ctx.housing, r);
            draw.model(
                &ctx.model,
                &ctx.wear,
                0.02 + 0.05 * r as f64,
                ctx.config.step_s,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    assert!(
        models.iter().any(|m| m.shaft_terms().any()),
        "shaft orders on"
    );
    let profile = axlediag::model::schedule::SpeedProfile::new(&[
        (0.0, 1311.0),
        (0.1, 1311.0),
        (0.35, 3900.0),
    ])?;
    let cfg = SynthConfig {
        speed_rpm: 1311.0,
        torque_nm: 153.0,
        cycle: axlediag::model::CycleKind::Constant,
        duration_s: 0.35,
        speed_profile: Some(profile),
        ..SynthConfig::default()
    };
    let schedule = TorqueSchedule::Constant(153.0);
    let batched = synthesize_batch(&models, &ctx.housing, &cfg, &schedule, Rendered::Lean)?;
    for (i, (m, run)) in models.iter().zip(batched).enumerate() {
        let run = run?;
        let one = synthesize_schedule(m, &ctx.housing, None, &cfg, &schedule, Rendered::Lean)?;
        assert_same_run(i, &(run.recording, run.truth), &(one.recording, one.truth));
    }
    Ok(())
}
