//! The model beside the bench: the model at a recording's own operating point and torque sequence,
//! at a chosen wear level, synthesized through the virtual bench and analysed by the same code as
//! the recording, then tabulated side by side (orders, indicators, segment features).

use crate::error::DiagnoseError;
use serde::Serialize;

use crate::bench::{Rendered, SynthConfig, synthesize_schedule};
use crate::diagnose::{FeatureVector, LibraryContext, Measured, TRANSITION_S, measure, phase_kind};
use crate::dsp::order::OrderValue;
use crate::error::{Error, Result};
use crate::features::{
    Analysis, BlockOptions, FeatureId, FeatureOptions, GearMetric, analyze_recording,
};
use crate::ingest::Recording;
use crate::model::schedule::{TorquePhase, TorqueSchedule};
use crate::model::wear::WearLevel;

/// One row of the order table.
#[derive(Debug, Clone, Serialize)]
pub struct OrderRow {
    /// Channel name.
    pub channel: String,
    /// Order name (`mesh_1x`, …).
    pub order_name: String,
    /// Order re the pinion shaft.
    pub order: f64,
    /// Bench amplitude, channel unit (None above Nyquist).
    pub bench: Option<f64>,
    /// Model amplitude, channel unit (None above Nyquist).
    pub model: Option<f64>,
    /// 20 log10(model / bench), dB.
    pub model_over_bench_db: Option<f64>,
}

/// One row of the indicator table.
#[derive(Debug, Clone, Serialize)]
pub struct IndicatorRow {
    /// Channel name.
    pub channel: String,
    /// Indicator name.
    pub indicator: String,
    /// Bench value.
    pub bench: Option<f64>,
    /// Model value.
    pub model: Option<f64>,
}

/// One regime segment's compared features, bench and model.
#[derive(Debug, Clone, Serialize)]
pub struct SegmentCompare {
    /// Segment index.
    pub index: usize,
    /// Regime name.
    pub regime: String,
    /// The bench segment's features (natural-log units).
    pub bench: FeatureVector,
    /// The model segment's features (empty when the model has no such segment).
    pub model: FeatureVector,
}

/// The model beside the bench.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The wear level the model ran at.
    pub level: WearLevel,
    /// Pinion teeth of the model.
    pub z_pinion: u32,
    /// Pinion speed the model ran at (the recording's mean), rpm.
    pub speed_rpm: f64,
    /// The recording's own torque sequence the model ran.
    pub schedule: TorqueSchedule,
    /// Order table (every channel the two have in common, by name).
    pub orders: Vec<OrderRow>,
    /// Indicator table.
    pub indicators: Vec<IndicatorRow>,
    /// Segment features.
    pub segments: Vec<SegmentCompare>,
    /// The bench recording's analysis.
    pub bench: Analysis,
    /// The model recording's analysis.
    pub model: Analysis,
    /// The bench recording measured for the comparator.
    pub bench_measured: Measured,
    /// The model recording measured for the comparator.
    pub model_measured: Measured,
}

/// Runs the model at `rec`'s own operating point and torque sequence at wear `level`, with sensor
/// noise seed `seed`, through the virtual bench of `ctx`, and tabulates it beside `rec`, both
/// analysed with `fopts` (e.g. [`LibraryContext::feature_options`] with a stated speed).
///
/// # Errors
/// [`DiagnoseError::NotDiagnosable`] when a segment has no finite mean torque; the measurement's, the
/// model's and the synthesis's errors.
pub fn compare_to_model(
    rec: &Recording,
    ctx: &LibraryContext,
    level: &WearLevel,
    seed: u64,
    fopts: &FeatureOptions,
) -> Result<Comparison> {
    let model = level.apply(&ctx.model, &ctx.wear.base_error_profile)?;
    let bench_m = measure(rec, fopts, &ctx.config)?;
    if bench_m.segments.iter().any(|s| !s.torque_nm.is_finite()) {
        return Err(Error::Diagnose(DiagnoseError::NotDiagnosable {
            path: rec.source.clone(),
            what: "segment torque".into(),
            expected: "a finite mean torque in every segment".into(),
            got: "a segment without one".into(),
        }));
    }
    let speed = bench_m.features.operating_point.speed_rpm_mean;
    let schedule = own_schedule(&bench_m);
    let cfg = SynthConfig {
        speed_rpm: speed,
        torque_nm: bench_m.segments.first().map_or(0.0, |s| s.torque_nm),
        duration_s: rec.duration_s(),
        seed,
        sample_rate_hz: rec.sample_rate_hz,
        ..SynthConfig::default()
    };
    let syn = synthesize_schedule(
        &model,
        &ctx.housing,
        Some(level),
        &cfg,
        &schedule,
        Rendered::All,
    )?;
    let model_m = measure(&syn.recording, fopts, &ctx.config)?;
    let blocks = BlockOptions::default();
    let bench_an = analyze_recording(rec, fopts, &blocks)?;
    let model_an = analyze_recording(&syn.recording, fopts, &blocks)?;

    // Tables: every channel the two have in common (by the name the model knows its role by).
    let mut orders = Vec::new();
    let mut inds = Vec::new();
    for bc in &bench_an.features.channels {
        let model_name = rec
            .channel(&bc.channel)
            .map_or(bc.channel.as_str(), |c| c.spec.model_name());
        let Some(mc) = model_an.features.channel(model_name) else {
            continue;
        };
        for bo in &bc.orders {
            let mo = mc.order(&bo.name);
            let (b, m) = (amp(&bo.value), mo.and_then(|o| amp(&o.value)));
            orders.push(OrderRow {
                channel: bc.channel.clone(),
                order_name: bo.name.clone(),
                order: bo.order,
                bench: b,
                model: m,
                model_over_bench_db: match (b, m) {
                    (Some(b), Some(m)) if b > 0.0 && m > 0.0 => Some(20.0 * (m / b).log10()),
                    _ => None,
                },
            });
        }
        for id in INDICATORS {
            inds.push(IndicatorRow {
                channel: bc.channel.clone(),
                indicator: id.key().into_owned(),
                bench: id.value(bc),
                model: id.value(mc),
            });
        }
    }
    let segments: Vec<SegmentCompare> = bench_m
        .segments
        .iter()
        .enumerate()
        .map(|(i, s)| SegmentCompare {
            index: i,
            regime: s.regime.as_str().to_string(),
            bench: s.features.clone(),
            model: model_m
                .segments
                .get(i)
                .map(|m| m.features.clone())
                .unwrap_or_default(),
        })
        .collect();
    Ok(Comparison {
        level: *level,
        z_pinion: model.z_pinion(),
        speed_rpm: speed,
        schedule,
        orders,
        indicators: inds,
        segments,
        bench: bench_an,
        model: model_an,
        bench_measured: bench_m,
        model_measured: model_m,
    })
}

fn amp(v: &OrderValue) -> Option<f64> {
    match v {
        OrderValue::Amplitude(a) => Some(*a),
        OrderValue::AboveNyquist { .. } => None,
    }
}

/// The indicators tabulated (`indicators.csv`, compare.json), under their [`FeatureId::key`].
const INDICATORS: [FeatureId; 11] = [
    FeatureId::RmsAc,
    FeatureId::Kurtosis,
    FeatureId::CrestFactor,
    FeatureId::Gear(GearMetric::Fm0),
    FeatureId::Gear(GearMetric::Fm4),
    FeatureId::Gear(GearMetric::M6a),
    FeatureId::Gear(GearMetric::Er),
    FeatureId::Gear(GearMetric::Slf),
    FeatureId::GearShaft(GearMetric::Fm4),
    FeatureId::GearShaft(GearMetric::Er),
    FeatureId::EnvelopePinion1x,
];

/// The recording's own torque sequence: one phase per measured segment, its mean torque, its
/// full length (the last phase to the end of the recording).
fn own_schedule(m: &Measured) -> TorqueSchedule {
    TorqueSchedule::Cycle {
        phases: m
            .segments
            .iter()
            .map(|s| TorquePhase {
                kind: phase_kind(s.regime),
                duration_s: s.t_end_s - s.t_start_s,
                torque_nm: s.torque_nm,
            })
            .collect(),
        transition_s: TRANSITION_S,
    }
}
