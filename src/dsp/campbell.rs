//! The Campbell (waterfall) map of a speed sweep: short-time amplitude spectra of one channel,
//! each tagged with the mean pinion speed over its frame and averaged in rpm bins
//! ([`campbell_map`] → [`CampbellMap`]). An order k shows as the line freq = k·rpm/60; a
//! structural resonance as a horizontal band that every order lights up as it crosses it.
//!
//! | parameter | default ([`CampbellOptions::for_rate`]) | purpose |
//! |---|---|---|
//! | `frame_len` | the power of two nearest [`CAMPBELL_FRAME_S`]·fs (1024 at 4 kHz) | samples per short-time spectrum; frames overlap by half |
//! | `bin_width_rpm` | [`CAMPBELL_BIN_WIDTH_RPM`] | width of the rpm bins |
//!
//! Spectra are those of [`crate::dsp::spectrum`]: one-sided, peak amplitude, periodic Hann with
//! its coherent gain corrected, mean removed per frame (a tone of amplitude A on a bin reads A).
//! A bin's spectrum is the linear mean of its frames' amplitude spectra, as `spectrum.csv`'s.
//! A frame's speed is the shaft-angle curve's revolutions over the frame divided by its duration;
//! frames that reach outside the first and last revolution times are left out (the speed there
//! would be extrapolated). Bins are the fixed grid [m, m + 1)·width (centre (m + ½)·width).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::dsp::order::{ShaftAngle, check_positive};
use crate::dsp::spectrum::{SpectrumAnalyzer, SpectrumOptions};
use crate::dsp::validate;
use crate::error::{Error, Result};

/// Target frame duration of the short-time spectra, s. In a 20 s sweep of 1300 → 3900 rpm the
/// mesh order 9 moves 4.9 Hz in 0.25 s, about one bin of a 0.25 s frame (4 Hz): longer frames smear
/// the order lines along frequency, shorter ones widen every bin.
pub const CAMPBELL_FRAME_S: f64 = 0.25;

/// Default rpm bin width, rpm: about 2 % of a 2500 rpm operating point, fine enough to resolve a
/// resonance crossing of an order line, coarse enough for several frames per bin in a 20 s sweep.
pub const CAMPBELL_BIN_WIDTH_RPM: f64 = 50.0;

/// Options of [`campbell_map`] (table in the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CampbellOptions {
    /// Samples per frame (≥ 16); frames start every `frame_len / 2` samples.
    pub frame_len: usize,
    /// Width of the rpm bins, rpm (finite, > 0).
    pub bin_width_rpm: f64,
}

impl CampbellOptions {
    /// The defaults for a recording sampled at `fs_hz` (Hz).
    pub fn for_rate(fs_hz: f64) -> CampbellOptions {
        let target = (CAMPBELL_FRAME_S * fs_hz).max(16.0);
        let up = (target as usize).next_power_of_two();
        let down = (up / 2).max(16);
        let frame_len = if (up as f64 / target) <= (target / down as f64) {
            up
        } else {
            down
        };
        CampbellOptions {
            frame_len,
            bin_width_rpm: CAMPBELL_BIN_WIDTH_RPM,
        }
    }

    fn check(&self) -> Result<()> {
        if self.frame_len < 16 {
            return Err(Error::InvalidArgument {
                name: "frame_len".into(),
                value: self.frame_len.to_string(),
                allowed: ">= 16 samples".into(),
            });
        }
        check_positive("bin_width_rpm", self.bin_width_rpm)
    }
}

/// A Campbell map: amplitude spectra averaged in rpm bins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampbellMap {
    /// Centres of the rpm bins that hold at least one frame, rpm (ascending).
    pub rpm_centres: Vec<f64>,
    /// Frequencies of the spectral bins, Hz (k·fs/frame_len, k = 0..=frame_len/2).
    pub freq_hz: Vec<f64>,
    /// `amplitude[rpm bin][freq]`: mean one-sided peak amplitude, in the channel's unit.
    pub amplitude: Vec<Vec<f64>>,
    /// Frames averaged per rpm bin.
    pub frames: Vec<usize>,
}

/// The Campbell map of `x` sampled at `fs_hz` (Hz; sample i at t = i / fs) whose pinion
/// revolutions start at `rev_times_s` (s).
///
/// # Errors
/// [`Error::InvalidArgument`] for bad options or rate; the errors of
/// [`ShaftAngle::from_rev_times`]; [`crate::error::DspError::NonFinite`] for NaN/inf samples;
/// [`Error::TooShort`] when no frame lies between the first and last revolution time.
pub fn campbell_map(
    x: &[f64],
    fs_hz: f64,
    rev_times_s: &[f64],
    options: &CampbellOptions,
) -> Result<CampbellMap> {
    check_positive("fs_hz", fs_hz)?;
    options.check()?;
    validate::finite(x, "signal for the Campbell map")?;
    let curve = ShaftAngle::from_rev_times(rev_times_s)?;
    let mut bins = CampbellBins::new(options, fs_hz)?;
    bins.add_frames(x, &curve, 0, usize::MAX)?;
    let map = bins.finish();
    if map.rpm_centres.is_empty() {
        return Err(Error::TooShort {
            what: format!(
                "Campbell frames of {} samples between the first and last revolution time",
                options.frame_len
            ),
            needed: 1,
            got: 0,
        });
    }
    Ok(map)
}

/// Running sums of short-time spectra in fixed rpm bins: the accumulator behind
/// [`campbell_map`], which a block-wise analysis feeds block by block (frames sit on one grid of
/// the whole record, so blocks neither repeat nor skip them, except those across block joints).
#[derive(Debug)]
pub(crate) struct CampbellBins {
    analyzer: SpectrumAnalyzer,
    fs_hz: f64,
    bin_width_rpm: f64,
    scratch: Vec<f64>,
    /// bin index → (sum of amplitude spectra, frames).
    bins: BTreeMap<i64, (Vec<f64>, usize)>,
}

impl CampbellBins {
    /// Empty bins for `options` at `fs_hz` (checked by the caller).
    pub(crate) fn new(options: &CampbellOptions, fs_hz: f64) -> Result<CampbellBins> {
        options.check()?;
        let analyzer = SpectrumAnalyzer::new(options.frame_len, fs_hz, SpectrumOptions::default())?;
        Ok(CampbellBins {
            analyzer,
            fs_hz,
            bin_width_rpm: options.bin_width_rpm,
            scratch: vec![0.0; options.frame_len / 2 + 1],
            bins: BTreeMap::new(),
        })
    }

    /// Adds the frames of `x` (finite samples; sample 0 is sample `first_sample` of the record,
    /// `curve` in the time of `x`) that start on the record's frame grid (multiples of half a
    /// frame) before record sample `own_end_sample`.
    pub(crate) fn add_frames(
        &mut self,
        x: &[f64],
        curve: &ShaftAngle,
        first_sample: usize,
        own_end_sample: usize,
    ) -> Result<()> {
        let len = self.analyzer.len();
        let hop = len / 2;
        let mut s = first_sample.div_ceil(hop) * hop;
        let dur_s = len as f64 / self.fs_hz;
        while s + len <= first_sample + x.len() && s < own_end_sample {
            let i0 = s - first_sample;
            let t0 = i0 as f64 / self.fs_hz;
            if t0 >= curve.start_s() && t0 + dur_s <= curve.end_s() {
                let rpm = 60.0 * (curve.revs_at(t0 + dur_s) - curve.revs_at(t0)) / dur_s;
                self.analyzer
                    .process_finite_into(&x[i0..i0 + len], &mut self.scratch)?;
                let m = (rpm / self.bin_width_rpm).floor() as i64;
                let e = self
                    .bins
                    .entry(m)
                    .or_insert_with(|| (vec![0.0; len / 2 + 1], 0));
                for (a, v) in e.0.iter_mut().zip(&self.scratch) {
                    *a += v;
                }
                e.1 += 1;
            }
            s += hop;
        }
        Ok(())
    }

    /// Adds the sums of `other` (same options and rate).
    pub(crate) fn merge(&mut self, other: CampbellBins) {
        for (m, (sum, n)) in other.bins {
            let e = self
                .bins
                .entry(m)
                .or_insert_with(|| (vec![0.0; sum.len()], 0));
            for (a, v) in e.0.iter_mut().zip(&sum) {
                *a += v;
            }
            e.1 += n;
        }
    }

    /// The map: each bin's mean spectrum.
    pub(crate) fn finish(self) -> CampbellMap {
        let freq_hz = self.analyzer.freq_hz();
        let width = self.bin_width_rpm;
        let mut map = CampbellMap {
            rpm_centres: Vec::with_capacity(self.bins.len()),
            freq_hz,
            amplitude: Vec::with_capacity(self.bins.len()),
            frames: Vec::with_capacity(self.bins.len()),
        };
        for (m, (sum, n)) in self.bins {
            map.rpm_centres.push((m as f64 + 0.5) * width);
            map.amplitude
                .push(sum.into_iter().map(|a| a / n as f64).collect());
            map.frames.push(n);
        }
        map
    }
}
