//! Order tracking through a speed sweep: the complex amplitude of chosen orders in successive
//! windows of whole pinion revolutions ([`track_orders`] → [`OrderTrack`]), and order cuts, the
//! window values averaged in rpm bins ([`order_cuts`] → [`OrderCut`]).
//!
//! Method: every channel is resampled onto the equal-angle grid of [`AngleGrid`] (so an order is
//! a pure tone in angle whatever the speed does), cut into windows of `window_revs` whole
//! revolutions that overlap by half (`window_revs / 2` revolutions apart), and in each window the
//! DFT is evaluated at the exact order by a direct sum over the window's angle samples:
//!
//! X_k = 2 · Σ_j w_j (x_j − x̄_w) e^{−i2πk·θ_j} / Σ_j w_j,   θ_j = j / samples_per_rev (revolutions)
//!
//! with w the periodic Hann window over the window and x̄_w the Hann-weighted mean, so a signal
//! A·cos(2πk·θ + φ) reads A·e^{iφ}, θ counted from the first revolution time given.
//!
//! | choice | value | why |
//! |---|---|---|
//! | window | periodic Hann, coherent gain (Σw) corrected | Exact for orders that fall on a bin of the window (k·window_revs an integer, e.g. every integer order): Hann's DFT is zero two bins away, so other such orders, the DC and the negative-frequency image contribute nothing. For other orders (the gear order Z1/Z2) leakage falls as 1/(π·d³) with the distance d in bins (8.8e-4 for the image of 9/43 over 16 revolutions, d = 6.7), where a rectangular window leaks 1/(π·d) (5 %). |
//! | mean removal | Hann-weighted mean | A constant offset leaks into orders below 2/window_revs; the weighted mean removes it exactly. |
//! | overlap | half a window | Hann windows at half overlap sum to a constant, so every revolution weighs the same in an order cut. |
//! | interpolation gain | divided out | The 6-point Lagrange interpolation of the angle grid loses 0.13 % at 0.14·fs and 3 % at 0.25·fs (module docs of [`crate::dsp::order`]); each value is divided by the mean interpolation gain at the order's frequency at the window's mean speed. |
//! | band limit | [`NYQUIST_FRACTION`]·fs | An order whose frequency at the window's top speed exceeds 0.45·fs is `None`, never a number. |
//!
//! Order cuts average the complex window values of each rpm bin (a coherent mean: a steady
//! order keeps its amplitude and phase, uncorrelated noise falls by the square root of the
//! window count). Bins are a fixed grid of `bin_width_rpm` (bin m covers [m, m + 1)·width, centred
//! at (m + ½)·width), so cuts of different recordings line up.

use std::collections::BTreeMap;

use rayon::prelude::*;
use rustfft::num_complex::Complex64;

use crate::dsp::order::{
    AngleGrid, NYQUIST_FRACTION, ShaftAngle, check_positive, hann_periodic, lagrange6_mean_gain,
    min_samples_per_rev,
};
use crate::error::{DspError, Error, Result};

/// Fewest samples per revolution of the tracking grid: the Hann main lobe (±2/window_revs orders)
/// of any order below the band limit then stays below the grid's Nyquist order.
pub const TRACK_MIN_SAMPLES_PER_REV: usize = 64;

/// One tracking window: a whole number of pinion revolutions.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackWindow {
    /// Time of the window's first revolution start, s.
    pub start_s: f64,
    /// Time of the revolution start that ends the window, s.
    pub end_s: f64,
    /// Mean pinion speed over the window (revolutions / duration), rpm.
    pub speed_rpm: f64,
    /// Spread of the per-revolution speeds inside the window, (max − min) / mean (dimensionless).
    pub speed_change: f64,
}

/// Complex amplitudes of orders per window: `values[channel][order][window]`, each the peak
/// amplitude of a cosine at that order referenced to the shaft angle (a signal A·cos(k·θ + φ)
/// gives A·e^{iφ}); `None` where the order's frequency at the window's top speed exceeds
/// 0.45·fs (above the anti-alias band).
#[derive(Debug, Clone, PartialEq)]
pub struct OrderTrack {
    /// Orders tracked, re pinion.
    pub orders: Vec<f64>,
    /// Revolutions per window.
    pub window_revs: usize,
    /// The windows, in time order.
    pub windows: Vec<TrackWindow>,
    /// `values[channel][order][window]`, in the channel's unit.
    pub values: Vec<Vec<Vec<Option<Complex64>>>>,
}

/// Order cut: window values averaged in rpm bins (coherent complex mean), with the number of
/// windows per bin. Bins where the order is above the band in every window are left out.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OrderCut {
    /// Channel name.
    pub channel: String,
    /// Order, re pinion.
    pub order: f64,
    /// Bin centres, rpm (ascending).
    pub rpm_centres: Vec<f64>,
    /// Amplitude of the coherent mean per bin, peak, in the channel's unit.
    pub amplitude: Vec<f64>,
    /// Phase of the coherent mean per bin, rad (−π, π], referenced to the shaft angle.
    pub phase_rad: Vec<f64>,
    /// Windows averaged per bin.
    pub windows: Vec<usize>,
}

/// Tracks `orders` (re pinion, finite, > 0) on every channel of a record sampled at `fs_hz`,
/// whose pinion revolutions start at `rev_times_s` (s, t = 0 at the first sample), in windows of
/// `window_revs` revolutions (≥ 2) half a window apart (method in the module docs).
///
/// # Errors
/// [`Error::TooShort`] without channels; [`Error::InvalidArgument`] for a bad rate, order or
/// `window_revs`, channels of unequal length or revolution times outside the record;
/// [`DspError::TooFewRevolutions`] for fewer than `window_revs` revolutions;
/// [`DspError::NonFinite`] for NaN/inf samples.
pub fn track_orders(
    channels: &[&[f64]],
    fs_hz: f64,
    rev_times_s: &[f64],
    orders: &[f64],
    window_revs: usize,
) -> Result<OrderTrack> {
    check_positive("fs_hz", fs_hz)?;
    check_track_params(orders, window_revs)?;
    let Some(first) = channels.first() else {
        return Err(Error::TooShort {
            what: "channels to track".into(),
            needed: 1,
            got: 0,
        });
    };
    let revs = rev_times_s.len().saturating_sub(1);
    if revs < window_revs {
        return Err(Error::Dsp(DspError::TooFewRevolutions {
            needed: window_revs,
            got: revs,
        }));
    }
    let spr = min_samples_per_rev(fs_hz, rev_times_s)?.max(TRACK_MIN_SAMPLES_PER_REV);
    let grid = AngleGrid::new(first.len(), fs_hz, rev_times_s, spr)?;
    let angles = grid.resample_many(channels)?;
    let data: Vec<&[f64]> = angles.iter().map(|a| a.data.as_slice()).collect();
    track_angle_signals(&data, spr, fs_hz, rev_times_s, orders, window_revs)
}

/// Checks the orders (finite, > 0) and the window length (≥ 2 revolutions: a Hann window over one
/// revolution would put order 1 on the window's first bin, where the DC leaks).
pub(crate) fn check_track_params(orders: &[f64], window_revs: usize) -> Result<()> {
    if let Some(o) = orders.iter().find(|o| !(o.is_finite() && **o > 0.0)) {
        return Err(Error::InvalidArgument {
            name: "orders".into(),
            value: o.to_string(),
            allowed: "finite orders > 0".into(),
        });
    }
    if window_revs < 2 {
        return Err(Error::InvalidArgument {
            name: "window_revs".into(),
            value: window_revs.to_string(),
            allowed: ">= 2 revolutions".into(),
        });
    }
    Ok(())
}

/// [`track_orders`] on signals already on the angle grid: `angles[c]` holds `samples_per_rev`
/// samples per revolution of `rev_times_s` (parameters checked by the caller). Fewer revolutions
/// than a window give no windows.
pub(crate) fn track_angle_signals(
    angles: &[&[f64]],
    samples_per_rev: usize,
    fs_hz: f64,
    rev_times_s: &[f64],
    orders: &[f64],
    window_revs: usize,
) -> Result<OrderTrack> {
    let revs = rev_times_s.len().saturating_sub(1);
    let hop = (window_revs / 2).max(1);
    let starts: Vec<usize> = (0..)
        .map(|m| m * hop)
        .take_while(|r| r + window_revs <= revs)
        .collect();
    let n = window_revs * samples_per_rev;
    let hann = hann_periodic(n);
    let hann_sum: f64 = hann.iter().sum();
    let limit_hz = NYQUIST_FRACTION * fs_hz;
    // Highest order whose Hann main lobe (±2 bins of 1/window_revs orders) fits under the grid's
    // Nyquist order.
    let top_order = 0.5 * samples_per_rev as f64 - 2.0 / window_revs as f64;
    // e^{−i2πk·i/samples_per_rev} over one revolution, per order (real and imaginary parts, so
    // that the dot products vectorize).
    let tables: Vec<(Vec<f64>, Vec<f64>)> = orders
        .iter()
        .map(|&k| {
            (0..samples_per_rev)
                .map(|i| {
                    let a = -2.0 * std::f64::consts::PI * k * i as f64 / samples_per_rev as f64;
                    (a.cos(), a.sin())
                })
                .unzip()
        })
        .collect();
    // Per window: its description and values[order][channel].
    type WindowOut = (TrackWindow, Vec<Vec<Option<Complex64>>>);
    let per_window: Vec<WindowOut> = starts
        .par_iter()
        .map(|&r| -> Result<WindowOut> {
            let times = &rev_times_s[r..=r + window_revs];
            let (t0, t1) = (times[0], times[window_revs]);
            let speed_rpm = 60.0 * window_revs as f64 / (t1 - t0);
            let (lo, hi) = times
                .windows(2)
                .map(|w| 60.0 / (w[1] - w[0]))
                .fold((f64::INFINITY, 0.0_f64), |(a, b), v| (a.min(v), b.max(v)));
            let top_rev_s = ShaftAngle::from_rev_times(times)?.max_rate_hz();
            let window = TrackWindow {
                start_s: t0,
                end_s: t1,
                speed_rpm,
                speed_change: (hi - lo) / speed_rpm,
            };
            let j0 = r * samples_per_rev;
            // The Hann-weighted samples of each channel, shared by every order.
            let weighted: Vec<Vec<f64>> = angles
                .iter()
                .map(|x| {
                    x[j0..j0 + n]
                        .iter()
                        .zip(hann.iter())
                        .map(|(a, w)| a * w)
                        .collect()
                })
                .collect();
            let values = orders
                .iter()
                .zip(&tables)
                .map(|(&k, (t_re, t_im))| {
                    if k * top_rev_s > limit_hz || k > top_order {
                        return vec![None; angles.len()];
                    }
                    // Σ_j v_j e^{−i2πkθ_j} revolution by revolution: e^{−i2πk·(r + rev)} times
                    // the revolution's dot with the order's table (exact phase at every start).
                    let starts: Vec<Complex64> = (0..window_revs)
                        .map(|rev| {
                            let turns = (k * (r + rev) as f64).fract();
                            Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * turns)
                        })
                        .collect();
                    let sum_rev = |v: &[f64]| -> Complex64 {
                        v.chunks_exact(samples_per_rev)
                            .zip(&starts)
                            .map(|(c, e)| e * Complex64::new(dot(c, t_re), dot(c, t_im)))
                            .sum()
                    };
                    let sum_w = sum_rev(&hann);
                    let gain = lagrange6_mean_gain(k * speed_rpm / 60.0 / fs_hz);
                    weighted
                        .iter()
                        .map(|xw| {
                            let mean = xw.iter().sum::<f64>() / hann_sum;
                            Some((sum_rev(xw) - sum_w * mean) * (2.0 / hann_sum) / gain)
                        })
                        .collect()
                })
                .collect();
            Ok((window, values))
        })
        .collect::<Result<_>>()?;
    let mut values = vec![vec![Vec::with_capacity(per_window.len()); orders.len()]; angles.len()];
    let mut windows = Vec::with_capacity(per_window.len());
    for (w, by_order) in per_window {
        windows.push(w);
        for (o, by_channel) in by_order.into_iter().enumerate() {
            for (c, v) in by_channel.into_iter().enumerate() {
                values[c][o].push(v);
            }
        }
    }
    Ok(OrderTrack {
        orders: orders.to_vec(),
        window_revs,
        windows,
        values,
    })
}

/// Σ a_i·b_i over four lanes (vectorizes; the lanes summed at the end).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    acc[0] + acc[1] + acc[2] + acc[3] + tail
}

/// Order cuts of every channel and order of `track`: the window values averaged in bins of
/// `bin_width_rpm` (rpm) by the window's mean speed. Channel c is named `channel_names[c]`
/// (`channel_<c>` where the list is short). A width that is not finite and > 0 gives no cuts.
pub fn order_cuts(
    track: &OrderTrack,
    channel_names: &[String],
    bin_width_rpm: f64,
) -> Vec<OrderCut> {
    if !(bin_width_rpm.is_finite() && bin_width_rpm > 0.0) {
        return Vec::new();
    }
    let mut bins = CutBins::new(bin_width_rpm, &track.orders, track.values.len());
    bins.add(track, 0.0);
    bins.finish(channel_names)
}

/// Running coherent sums of order values in fixed rpm bins: the accumulator behind
/// [`order_cuts`], which a block-wise analysis feeds one block's track at a time.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CutBins {
    bin_width_rpm: f64,
    orders: Vec<f64>,
    /// `sums[channel][order]`: bin index → (sum of values, windows).
    sums: Vec<Vec<BTreeMap<i64, (Complex64, usize)>>>,
}

impl CutBins {
    /// Empty bins of `bin_width_rpm` for `channels` channels and `orders`.
    pub(crate) fn new(bin_width_rpm: f64, orders: &[f64], channels: usize) -> CutBins {
        CutBins {
            bin_width_rpm,
            orders: orders.to_vec(),
            sums: vec![vec![BTreeMap::new(); orders.len()]; channels],
        }
    }

    /// Adds every window of `track` (same orders and channels as the bins). `revs_offset` is the
    /// shaft angle, in revolutions, of the track's angle origin on the angle scale of the bins:
    /// each value of order k is turned by e^{−i2πk·offset}, so that tracks of successive blocks
    /// share one phase reference (a no-op for integer orders and offsets).
    pub(crate) fn add(&mut self, track: &OrderTrack, revs_offset: f64) {
        if !(self.bin_width_rpm.is_finite() && self.bin_width_rpm > 0.0) {
            return;
        }
        for (by_order, track_c) in self.sums.iter_mut().zip(&track.values) {
            for ((bins, vals), &k) in by_order.iter_mut().zip(track_c).zip(&self.orders) {
                let turn = Complex64::from_polar(
                    1.0,
                    -2.0 * std::f64::consts::PI * (k * revs_offset).fract(),
                );
                for (w, v) in track.windows.iter().zip(vals) {
                    let Some(v) = v else { continue };
                    let m = (w.speed_rpm / self.bin_width_rpm).floor() as i64;
                    let e = bins.entry(m).or_insert((Complex64::new(0.0, 0.0), 0));
                    e.0 += v * turn;
                    e.1 += 1;
                }
            }
        }
    }

    /// The cuts, channel by channel and order by order (names as in [`order_cuts`]).
    pub(crate) fn finish(self, channel_names: &[String]) -> Vec<OrderCut> {
        let width = self.bin_width_rpm;
        let mut out = Vec::new();
        for (c, by_order) in self.sums.into_iter().enumerate() {
            let channel = channel_names
                .get(c)
                .cloned()
                .unwrap_or_else(|| format!("channel_{c}"));
            for (bins, &order) in by_order.into_iter().zip(&self.orders) {
                let mut cut = OrderCut {
                    channel: channel.clone(),
                    order,
                    rpm_centres: Vec::with_capacity(bins.len()),
                    amplitude: Vec::with_capacity(bins.len()),
                    phase_rad: Vec::with_capacity(bins.len()),
                    windows: Vec::with_capacity(bins.len()),
                };
                for (m, (sum, count)) in bins {
                    let mean = sum / count as f64;
                    cut.rpm_centres.push((m as f64 + 0.5) * width);
                    cut.amplitude.push(mean.norm());
                    cut.phase_rad.push(mean.arg());
                    cut.windows.push(count);
                }
                out.push(cut);
            }
        }
        out
    }
}
