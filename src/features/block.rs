//! One block of frames ([`analyze_block`]): its speed, the angle grid every channel is resampled
//! onto in one pass, the channels analysed in parallel, and what the block yields for the drivers
//! ([`BlockOut`]).

use crate::error::FeatureError;
use rayon::prelude::*;

use super::channel::{ChannelOut, analyze_channel};
use super::runup::{BlockRunUp, RunUpContext, block_runup, campbell_channels, tracked_orders};
use super::speed::block_speed;
use super::types::{FeatureOptions, Features, MIN_SAMPLES_PER_REV, OperatingPointFeatures};
use crate::dsp::order::{AngleGrid, OrderSet, OrderSpectrum, ShaftAngle, min_samples_per_rev};
use crate::dsp::stats::Moments;
use crate::dsp::validate;
use crate::error::{Error, Result};
use crate::ingest::{ChannelKind, ChannelSpec};

/// Everything one block yields.
pub(super) struct BlockOut {
    pub(super) features: Features,
    pub(super) residuals: Vec<Option<Vec<f64>>>,
    pub(super) gear_shaft_residuals: Vec<Option<Vec<f64>>>,
    pub(super) spectra: Vec<Option<Vec<f64>>>,
    pub(super) order_spectra: Vec<OrderSpectrum>,
    pub(super) speed_points: Vec<(f64, f64)>,
    pub(super) revs_first_hop: f64,
    pub(super) torque: Option<(String, Moments)>,
    /// (channel index in the recording, moments of the block) of every analysed channel.
    pub(super) moments: Vec<(usize, Moments)>,
    /// The block's order track and short-time spectra, when asked for.
    pub(super) runup: Option<BlockRunUp>,
}

/// The features of one block of frames starting at `t0` s: its speed, its angle grid, every
/// non-tacho channel analysed in parallel (torque and regime are filled in by the drivers, which
/// know the whole recording's deadband); with `runup`, also the block's run-up products.
#[allow(clippy::too_many_arguments)]
pub(super) fn analyze_block(
    data: &[&[f64]],
    specs: &[ChannelSpec],
    fs: f64,
    t0: f64,
    hop_s: f64,
    opts: &FeatureOptions,
    (frame_len, runup): (Option<usize>, Option<RunUpContext>),
    path: &std::path::Path,
) -> Result<BlockOut> {
    let frames = data.first().map_or(0, |c| c.len());
    let duration_s = frames as f64 / fs;
    let speed = block_speed(data, specs, fs, opts, path)?;
    let spr = min_samples_per_rev(fs, &speed.rev_times_s)?
        .max(MIN_SAMPLES_PER_REV)
        .max((8 * opts.kinematics.z_pinion as usize + 16).next_power_of_two());
    let set = OrderSet {
        z_pinion: opts.kinematics.z_pinion,
        z_gear: opts.kinematics.z_gear,
    };
    let curve = ShaftAngle::from_rev_times(&speed.rev_times_s)?;
    let grid = AngleGrid::new(frames, fs, &speed.rev_times_s, spr)?;
    let revs = (curve.revs_at(duration_s) - curve.revs_at(0.0)).max(0.0);
    let revs_first_hop = (curve.revs_at(hop_s.min(duration_s)) - curve.revs_at(0.0)).max(0.0);
    let idx: Vec<usize> = (0..specs.len())
        .filter(|&i| specs[i].kind != ChannelKind::Tacho)
        .collect();
    let in_channel = |i: usize| {
        let channel = specs[i].name.clone();
        move |e: Error| {
            Error::Features(FeatureError::InChannel {
                channel,
                source: Box::new(e),
            })
        }
    };
    for &i in &idx {
        validate::finite(data[i], "signal samples").map_err(in_channel(i))?;
    }
    // All channels resampled in one pass over the grid's weights.
    let signals: Vec<&[f64]> = idx.iter().map(|&i| data[i]).collect();
    let angles = grid.resample_many_finite(&signals);
    let runup = match runup {
        Some(ctx) => {
            let views: Vec<&[f64]> = angles.iter().map(|a| a.data.as_slice()).collect();
            let orders: Vec<f64> = tracked_orders(&opts.kinematics)
                .iter()
                .map(|o| o.order)
                .collect();
            Some(block_runup(
                ctx,
                data,
                &campbell_channels(specs),
                &views,
                spr,
                fs,
                &speed.rev_times_s,
                &curve,
                &orders,
            )?)
        }
        None => None,
    };
    let outs: Vec<ChannelOut> = idx
        .par_iter()
        .zip(angles)
        .map(|(&i, full)| {
            analyze_channel(data[i], &specs[i], fs, &speed, full, spr, &set, frame_len)
                .map_err(in_channel(i))
        })
        .collect::<Result<_>>()?;
    let moments: Vec<(usize, Moments)> = idx
        .iter()
        .zip(&outs)
        .map(|(&i, o)| (i, o.moments))
        .collect();
    let torque = crate::ingest::input_torque_index(specs).and_then(|i| {
        let m = moments.iter().find(|(j, _)| *j == i)?.1;
        Some((specs[i].name.clone(), m))
    });
    let z = f64::from(opts.kinematics.z_pinion);
    let mut channels = Vec::with_capacity(outs.len());
    let mut residuals = Vec::with_capacity(outs.len());
    let mut gear_shaft_residuals = Vec::with_capacity(outs.len());
    let mut spectra = Vec::with_capacity(outs.len());
    let mut order_spectra = Vec::with_capacity(outs.len());
    for o in outs {
        channels.push(o.features);
        residuals.push(o.residual);
        gear_shaft_residuals.push(o.gear_shaft_residual);
        spectra.push(o.spectrum);
        order_spectra.push(o.order_spectrum);
    }
    Ok(BlockOut {
        features: Features {
            t_start_s: t0,
            duration_s,
            sample_rate_hz: fs,
            kinematics: opts.kinematics,
            samples_per_rev: spr,
            operating_point: OperatingPointFeatures {
                speed_rpm_mean: speed.mean,
                speed_rpm_min: speed.min,
                speed_rpm_max: speed.max,
                speed_estimated: speed.estimated,
                speed_source: speed.source.clone(),
                mesh_hz_mean: z * speed.mean / 60.0,
                pinion_revs: revs,
                meshing_cycles: revs * z,
                torque: None,
            },
            channels,
        },
        residuals,
        gear_shaft_residuals,
        spectra,
        order_spectra,
        speed_points: speed.per_rev.iter().map(|&(t, r)| (t + t0, r)).collect(),
        revs_first_hop,
        torque,
        moments,
        runup,
    })
}
