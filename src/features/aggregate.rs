//! From blocks to the recording: the [`Reducer`] that folds each block into running sums as it
//! is analysed (NA4 trends, spectra, order spectra, speed profile), and [`finish`], which turns
//! them into the recording's [`Analysis`] (aggregate features, per-block rows, mean spectra).

use super::block::BlockOut;
use super::regime::{TorqueTrack, torque_features};
use super::runup::{RUNUP_SPEED_VARIATION, RunUpReducer};
use super::types::{
    Analysis, BlockRow, ChannelFeatures, ChannelOrderSpectrum, ChannelSpectrum, FeatureOptions,
    Features, GearFeatures, OperatingPointFeatures, OrderFeature, Products, WaveletBand,
};
use crate::dsp::order::{OrderSpectrum, OrderValue};
use crate::dsp::stats::Moments;
use crate::dsp::tsa::na4;
use crate::error::FeatureError;
use crate::error::{Error, Result};
use crate::ingest::{ChannelKind, ChannelSpec};

/// Folds each block into running sums as soon as it is analysed, so that memory stays bounded by
/// one block plus the small per-block features, whatever the recording's length.
#[derive(Default)]
pub(super) struct Reducer {
    products: Products,
    blocks: Vec<(Features, Option<(String, Moments)>)>,
    residual_hist: Vec<Vec<Vec<f64>>>,
    gear_shaft_residual_hist: Vec<Vec<Vec<f64>>>,
    /// Duration-weighted sums of the blocks' spectra, and their weights (s).
    spec_sum: Vec<Vec<f64>>,
    spec_cnt: Vec<f64>,
    ord_sum: Vec<OrderSum>,
    /// Longest block so far, s: a shorter tail block gets no NA4.
    longest_block_s: f64,
    speed: Vec<(f64, f64)>,
    runup: RunUpReducer,
}

/// Duration-weighted running sum of one channel's order spectra on the first block's order grid.
struct OrderSum {
    /// Revolutions of the first block (its bins per order).
    revs: usize,
    order: Vec<f64>,
    sum: Vec<f64>,
    /// Sum of the weights (block durations, s).
    weight_s: f64,
}

/// A block this much shorter than the longest before it (the tail of a recording) gets no NA4:
/// its time-synchronous average is over fewer revolutions, so its residual's variance is larger
/// by noise alone, and NA4 divides by the variance of the blocks before it.
const NA4_SHORT_BLOCK_FRACTION: f64 = 0.9;

impl Reducer {
    /// An empty reducer keeping `products`.
    pub(super) fn new(products: Products) -> Self {
        Reducer {
            products,
            ..Reducer::default()
        }
    }

    /// Folds one block in (its NA4 on each shaft over the blocks so far is set here). Means over
    /// blocks weight each by its duration, so a short tail block counts for its share of time.
    pub(super) fn add(&mut self, out: BlockOut) -> Result<()> {
        let mut f = out.features;
        let n_ch = f.channels.len();
        let w = f.duration_s;
        let short_tail = w < NA4_SHORT_BLOCK_FRACTION * self.longest_block_s;
        self.longest_block_s = self.longest_block_s.max(w);
        if self.blocks.is_empty() {
            self.residual_hist = vec![Vec::new(); n_ch];
            self.gear_shaft_residual_hist = vec![Vec::new(); n_ch];
            self.spec_sum = out
                .spectra
                .iter()
                .map(|s| vec![0.0; s.as_ref().map_or(0, Vec::len)])
                .collect();
            self.spec_cnt = vec![0.0; n_ch];
        }
        for (c, cf) in f.channels.iter_mut().enumerate() {
            let trend = |hist: &mut Vec<Vec<f64>>, r: &Vec<f64>| -> Result<Option<f64>> {
                if short_tail {
                    return Ok(None);
                }
                if hist.last().is_some_and(|p| p.len() != r.len()) {
                    hist.clear();
                }
                hist.push(r.clone());
                Ok(na4(hist)
                    .map_err(|e| {
                        Error::Features(FeatureError::InChannel {
                            channel: cf.channel.clone(),
                            source: Box::new(e),
                        })
                    })?
                    .filter(|v| v.is_finite()))
            };
            if let Some(Some(r)) = out.residuals.get(c) {
                let v = trend(&mut self.residual_hist[c], r)?;
                cf.gear.na4 = v;
            }
            if let (Some(Some(r)), Some(hist)) = (
                out.gear_shaft_residuals.get(c),
                self.gear_shaft_residual_hist.get_mut(c),
            ) {
                let v = trend(hist, r)?;
                if let Some(g) = cf.gear_shaft.as_mut() {
                    g.na4 = v;
                }
            }
            if let (Some(Some(sp)), Some(sum)) = (out.spectra.get(c), self.spec_sum.get_mut(c))
                && sp.len() == sum.len()
                && !sum.is_empty()
            {
                for (a, v) in sum.iter_mut().zip(sp) {
                    *a += w * v;
                }
                self.spec_cnt[c] += w;
            }
        }
        if matches!(self.products, Products::All | Products::NoWelch) {
            if self.ord_sum.is_empty() {
                // The first block's order spectra become the sums, on their own grids.
                self.ord_sum = out
                    .order_spectra
                    .into_iter()
                    .map(|o| OrderSum {
                        revs: o.revs,
                        order: o.order,
                        sum: o.amplitude.into_iter().map(|a| w * a).collect(),
                        weight_s: w,
                    })
                    .collect();
            } else {
                for (os, acc) in out.order_spectra.iter().zip(&mut self.ord_sum) {
                    if os.revs == acc.revs && os.amplitude.len() == acc.sum.len() {
                        for (a, v) in acc.sum.iter_mut().zip(&os.amplitude) {
                            *a += w * v;
                        }
                    } else {
                        for (a, &ord) in acc.sum.iter_mut().zip(&acc.order) {
                            *a += w * interp_order(os, ord);
                        }
                    }
                    acc.weight_s += w;
                }
            }
        }
        if let Some(r) = out.runup {
            self.runup.add(r);
        }
        for p in out.speed_points {
            if self.speed.last().is_none_or(|l| p.0 > l.0) {
                self.speed.push(p);
            }
        }
        self.blocks.push((f, out.torque));
        Ok(())
    }
}

/// The analysis of the recording from the folded blocks: each block's torque and regime (with the
/// whole recording's deadband), the aggregate operating point and channels, the mean spectra.
#[allow(clippy::too_many_arguments, clippy::too_many_lines)]
pub(super) fn finish(
    path: &std::path::Path,
    specs: &[ChannelSpec],
    fs: f64,
    opts: &FeatureOptions,
    reducer: Reducer,
    cum_cycles: Vec<f64>,
    moments: &[Moments],
    track: &TorqueTrack,
    frame_len: Option<usize>,
) -> Result<Analysis> {
    if reducer.blocks.is_empty() {
        return Err(Error::TooShort {
            what: format!("{}: frames", path.display()),
            needed: 16,
            got: 0,
        });
    }
    let max_abs = track.points.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    let deadband = (opts.regime.deadband_fraction * max_abs).max(opts.regime.floor_nm);
    let n_ch = reducer.blocks[0].0.channels.len();
    let mut blocks = Vec::with_capacity(reducer.blocks.len());
    for (k, (mut f, torque)) in reducer.blocks.into_iter().enumerate() {
        if let Some((name, m)) = torque {
            f.operating_point.torque = Some(torque_features(
                &name,
                m,
                &track.points,
                f.t_start_s,
                f.t_start_s + f.duration_s,
                deadband,
                &opts.regime,
            )?);
        }
        blocks.push(BlockRow {
            index: k,
            t_start_s: f.t_start_s,
            meshing_cycles: cum_cycles.get(k).copied().unwrap_or(0.0),
            features: f,
        });
    }
    // Means over blocks weight each block by its duration (a short tail block counts for its
    // share of time).
    let weights_s: Vec<f64> = blocks.iter().map(|b| b.features.duration_s).collect();
    let last = &blocks[blocks.len() - 1].features;
    let first_f = &blocks[0].features;
    // Aggregate operating point.
    let total_s: f64 = blocks.iter().map(|b| b.features.duration_s).sum();
    let speed_mean = if total_s > 0.0 {
        blocks
            .iter()
            .map(|b| b.features.operating_point.speed_rpm_mean * b.features.duration_s)
            .sum::<f64>()
            / total_s
    } else {
        first_f.operating_point.speed_rpm_mean
    };
    let speed_min = blocks
        .iter()
        .map(|b| b.features.operating_point.speed_rpm_min)
        .fold(f64::INFINITY, f64::min);
    let speed_max = blocks
        .iter()
        .map(|b| b.features.operating_point.speed_rpm_max)
        .fold(0.0, f64::max);
    let end_s = last.t_start_s + last.duration_s;
    let z = f64::from(opts.kinematics.z_pinion);
    let cycles = cum_cycles.last().copied().unwrap_or(0.0);
    let torque = match crate::ingest::input_torque_index(specs) {
        Some(ti) => Some(torque_features(
            &specs[ti].name,
            moments[ti],
            &track.points,
            0.0,
            end_s,
            deadband,
            &opts.regime,
        )?),
        None => None,
    };
    let op = OperatingPointFeatures {
        speed_rpm_mean: speed_mean,
        speed_rpm_min: if speed_min.is_finite() {
            speed_min
        } else {
            speed_mean
        },
        speed_rpm_max: speed_max,
        speed_estimated: blocks
            .iter()
            .any(|b| b.features.operating_point.speed_estimated),
        speed_source: last.operating_point.speed_source.clone(),
        mesh_hz_mean: z * speed_mean / 60.0,
        pinion_revs: cycles / z,
        meshing_cycles: cycles,
        torque,
    };
    // Aggregate channels.
    let non_tacho: Vec<usize> = (0..specs.len())
        .filter(|&i| specs[i].kind != ChannelKind::Tacho)
        .collect();
    // Duration-weighted mean of the blocks that have a value (one value per block, in order).
    let mean_opt = |vals: Vec<Option<f64>>| -> Option<f64> {
        let (sum, w) = vals
            .into_iter()
            .zip(&weights_s)
            .filter_map(|(v, &w)| v.map(|v| (v * w, w)))
            .fold((0.0, 0.0), |(s, t), (v, w)| (s + v, t + w));
        (w > 0.0).then(|| sum / w)
    };
    let mut channels = Vec::with_capacity(n_ch);
    for (c, &si) in non_tacho.iter().enumerate() {
        let (stats, rms_ac) = moments[si].stats();
        let per: Vec<&ChannelFeatures> = blocks.iter().map(|b| &b.features.channels[c]).collect();
        let orders = per[0]
            .orders
            .iter()
            .enumerate()
            .map(|(oi, o0)| {
                let vals: Vec<(OrderValue, f64)> = per
                    .iter()
                    .zip(&weights_s)
                    .filter_map(|(p, &w)| p.orders.get(oi).map(|o| (o.value, w)))
                    .collect();
                let above = vals
                    .iter()
                    .find(|(v, _)| matches!(v, OrderValue::AboveNyquist { .. }));
                let value = match above {
                    Some((v, _)) => *v,
                    None => {
                        let (s, t) = vals.iter().fold((0.0, 0.0), |(s, t), (v, w)| match v {
                            OrderValue::Amplitude(a) => (s + a * w, t + w),
                            OrderValue::AboveNyquist { .. } => (s, t + w),
                        });
                        OrderValue::Amplitude(if t > 0.0 { s / t } else { 0.0 })
                    }
                };
                let amplitude_over_rms = match value {
                    OrderValue::Amplitude(a) if rms_ac > 0.0 => {
                        Some(a / rms_ac).filter(|v| v.is_finite())
                    }
                    _ => None,
                };
                OrderFeature {
                    name: o0.name.clone(),
                    order: o0.order,
                    value,
                    amplitude_over_rms,
                }
            })
            .collect();
        let gear = GearFeatures {
            fm0: mean_opt(per.iter().map(|p| p.gear.fm0).collect()),
            fm4: mean_opt(per.iter().map(|p| p.gear.fm4).collect()),
            m6a: mean_opt(per.iter().map(|p| p.gear.m6a).collect()),
            m8a: mean_opt(per.iter().map(|p| p.gear.m8a).collect()),
            er: mean_opt(per.iter().map(|p| p.gear.er).collect()),
            slf: mean_opt(per.iter().map(|p| p.gear.slf).collect()),
            // The trend's value at the last block that has one (a short tail block has none).
            na4: per.iter().rev().find_map(|p| p.gear.na4),
        };
        let gs = |f: fn(&GearFeatures) -> Option<f64>| -> Option<f64> {
            mean_opt(
                per.iter()
                    .map(|p| p.gear_shaft.as_ref().and_then(f))
                    .collect(),
            )
        };
        let gear_shaft = per
            .iter()
            .any(|p| p.gear_shaft.is_some())
            .then(|| GearFeatures {
                fm0: gs(|g| g.fm0),
                fm4: gs(|g| g.fm4),
                m6a: gs(|g| g.m6a),
                m8a: gs(|g| g.m8a),
                er: gs(|g| g.er),
                slf: gs(|g| g.slf),
                na4: per
                    .iter()
                    .rev()
                    .find_map(|p| p.gear_shaft.as_ref().and_then(|g| g.na4)),
            });
        let wavelet_bands = per.iter().find_map(|p| p.wavelet_bands.as_ref()).map(|w0| {
            w0.iter()
                .enumerate()
                .map(|(i, b0)| WaveletBand {
                    fraction: mean_opt(
                        per.iter()
                            .map(|p| {
                                p.wavelet_bands
                                    .as_ref()
                                    .and_then(|w| w.get(i))
                                    .map(|b| b.fraction)
                            })
                            .collect(),
                    )
                    .unwrap_or(0.0),
                    ..*b0
                })
                .collect()
        });
        channels.push(ChannelFeatures {
            channel: per[0].channel.clone(),
            kind: per[0].kind,
            unit: per[0].unit.clone(),
            stats,
            rms_ac,
            orders,
            envelope_pinion_1x: mean_opt(per.iter().map(|p| p.envelope_pinion_1x).collect()),
            envelope_band_orders: per[0].envelope_band_orders,
            gear,
            gear_shaft,
            wavelet_bands,
        });
    }
    let features = Features {
        t_start_s: 0.0,
        duration_s: end_s,
        sample_rate_hz: fs,
        kinematics: opts.kinematics,
        samples_per_rev: first_f.samples_per_rev,
        operating_point: op,
        channels,
    };
    // Spectra and order spectra: means over blocks.
    let fl = frame_len.unwrap_or(16);
    let spectrum_freq_hz: Vec<f64> = (0..=fl / 2).map(|k| k as f64 * fs / fl as f64).collect();
    let mut spectra = Vec::with_capacity(n_ch);
    let mut order_spectra = Vec::with_capacity(n_ch);
    let ord_iter = reducer.ord_sum.into_iter();
    for (
        ((c, &si), sum),
        OrderSum {
            order: grid,
            sum: osum,
            weight_s: ord_w,
            ..
        },
    ) in non_tacho
        .iter()
        .enumerate()
        .zip(reducer.spec_sum)
        .zip(ord_iter)
    {
        let cnt = reducer.spec_cnt.get(c).copied().unwrap_or(0.0);
        let amplitude = if cnt > 0.0 && sum.len() == fl / 2 + 1 {
            sum.into_iter().map(|a| a / cnt).collect()
        } else {
            vec![0.0; fl / 2 + 1]
        };
        spectra.push(ChannelSpectrum {
            channel: specs[si].name.clone(),
            unit: specs[si].unit.clone(),
            amplitude,
        });
        order_spectra.push(ChannelOrderSpectrum {
            channel: specs[si].name.clone(),
            order: grid,
            amplitude: osum
                .into_iter()
                .map(|a| if ord_w > 0.0 { a / ord_w } else { 0.0 })
                .collect(),
        });
    }
    // What the caller did not ask for is left out, not filled with zeros.
    match reducer.products {
        Products::All => {}
        Products::NoWelch => spectra.clear(),
        Products::FeaturesOnly => {
            spectra.clear();
            order_spectra.clear();
        }
    }
    let speed_profile_rpm = reducer.speed;
    // A sweep, over the recording or inside one block, gets its order cuts and Campbell maps.
    let speed_variation = blocks
        .iter()
        .map(|b| b.features.operating_point.speed_spread())
        .fold(features.operating_point.speed_spread(), f64::max);
    let run_up = (reducer.products == Products::All && speed_variation > RUNUP_SPEED_VARIATION)
        .then(|| {
            reducer
                .runup
                .finish(specs, &opts.kinematics, fs, speed_variation)
        });
    debug_assert!(features.numbers().iter().all(|v| v.is_finite()));
    Ok(Analysis {
        source: path.to_path_buf(),
        features,
        blocks,
        spectrum_freq_hz,
        spectrum_frame_len: fl,
        spectra,
        order_spectra,
        speed_profile_rpm,
        run_up,
    })
}

/// Linear interpolation of an order spectrum at `order` (0 outside).
fn interp_order(s: &OrderSpectrum, order: f64) -> f64 {
    let b = order * s.revs as f64;
    if !b.is_finite() || b < 0.0 {
        return 0.0;
    }
    let i = b.floor() as usize;
    let f = b - i as f64;
    match (s.amplitude.get(i), s.amplitude.get(i + 1)) {
        (Some(&a), Some(&c)) => a + f * (c - a),
        (Some(&a), None) => a,
        _ => 0.0,
    }
}
