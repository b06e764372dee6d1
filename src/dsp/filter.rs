//! Streaming filters for signals produced step by step (the virtual bench's model-rate chain):
//! second-order IIR sections designed by the bilinear transform (a structural mode, a 2nd-order
//! Butterworth low-pass), a fractional delay line, and anti-alias decimators that stream the FIR
//! filters of [`crate::dsp::resample`] sample by sample with exactly the arithmetic of one dot
//! product per output.

use std::collections::VecDeque;
use std::f64::consts::PI;
use std::rc::Rc;

use crate::dsp::resample::TwoStageFir;

/// A second-order section with one denominator and several numerators (direct form II, shared
/// state): y_k = Σ b_k,i w_{n−i}, w_n = x_n − a1 w_{n−1} − a2 w_{n−2}.
#[derive(Debug, Clone)]
pub(crate) struct Biquad<const K: usize> {
    a1: f64,
    a2: f64,
    b: [[f64; 3]; K],
    w1: f64,
    w2: f64,
}

impl<const K: usize> Biquad<K> {
    #[inline]
    pub(crate) fn step(&mut self, x: f64) -> [f64; K] {
        let w0 = x - self.a1 * self.w1 - self.a2 * self.w2;
        let mut y = [0.0; K];
        for (yk, b) in y.iter_mut().zip(&self.b) {
            *yk = b[0] * w0 + b[1] * self.w1 + b[2] * self.w2;
        }
        self.w2 = self.w1;
        self.w1 = w0;
        y
    }
}

/// Bilinear transform of 1/(s² + 2ζω s + ω²) pre-warped at ω, step h: returns (a1, a2, a0) and
/// the z-polynomials of s², s and 1 over a0 (numerators for acceleration, velocity, displacement).
fn bilinear_mode(f_hz: f64, zeta: f64, h: f64) -> (f64, f64, [[f64; 3]; 3]) {
    let w = 2.0 * PI * f_hz;
    let k = w / (w * h / 2.0).tan();
    let a0 = k * k + 2.0 * zeta * w * k + w * w;
    let a1 = (2.0 * w * w - 2.0 * k * k) / a0;
    let a2 = (k * k - 2.0 * zeta * w * k + w * w) / a0;
    let s2 = [k * k / a0, -2.0 * k * k / a0, k * k / a0];
    let s1 = [k / a0, 0.0, -k / a0];
    let s0 = [1.0 / a0, 2.0 / a0, 1.0 / a0];
    (a1, a2, [s2, s1, s0])
}

/// A structural mode (a housing mode: natural frequency, damping ratio ζ, modal mass): F →
/// (acceleration, velocity) of unit mode shape, m/s² and m/s per N.
pub(crate) fn mode_filter(
    frequency_hz: f64,
    damping_ratio: f64,
    modal_mass_kg: f64,
    h: f64,
) -> Biquad<2> {
    let (a1, a2, [s2, s1, _]) = bilinear_mode(frequency_hz, damping_ratio, h);
    let g = 1.0 / modal_mass_kg;
    Biquad {
        a1,
        a2,
        b: [s2.map(|c| c * g), s1.map(|c| c * g)],
        w1: 0.0,
        w2: 0.0,
    }
}

/// Second-order Butterworth low-pass at `f_hz` (unit DC gain), state set to a steady input `x0`.
pub(crate) fn butterworth_lowpass(f_hz: f64, h: f64, x0: f64) -> Biquad<1> {
    let w = 2.0 * PI * f_hz;
    let zeta = std::f64::consts::FRAC_1_SQRT_2;
    let (a1, a2, [_, _, s0]) = bilinear_mode(f_hz, zeta, h);
    let b = s0.map(|c| c * w * w);
    // Steady state of w for a constant input x0: w = x0 / (1 + a1 + a2).
    let w0 = x0 / (1.0 + a1 + a2);
    Biquad {
        a1,
        a2,
        b: [b],
        w1: w0,
        w2: w0,
    }
}

/// Outputs computed together in one pass over the taps: independent accumulator chains, so the
/// dot products run at the multiply-add throughput instead of the add latency.
const DEC_BATCH: usize = 4;
/// Outputs' worth of input kept beyond one window before the buffer is compacted (one copy of a
/// window per this many outputs).
const DEC_SLACK_OUTPUTS: usize = 64;

/// Streaming anti-alias decimator: the output is the same as [`AntiAliasFir::decimate`] on the
/// whole signal (edges extended with the first and last sample), computed as samples arrive.
/// Each output is exactly [`dot`] of the taps with its window, whatever the batching.
///
/// [`AntiAliasFir::decimate`]: crate::dsp::resample::AntiAliasFir::decimate
#[derive(Debug, Clone)]
pub(crate) struct StreamDecimator {
    taps: Rc<[f64]>,
    factor: usize,
    half: usize,
    /// Output k is centred on input k·factor + `centre` (0 for a single stage).
    centre: isize,
    /// Inputs from the oldest window still needed; `buf[i]` is padded-signal index `base + i`
    /// (index 0 is the first sample, negative indices the left edge extension).
    buf: Vec<f64>,
    base: isize,
    /// Left edge extension value; `None` = the first sample.
    fill: Option<f64>,
    /// `buf.len()` at which the next batch of outputs has its windows complete.
    ready_len: usize,
    /// Compact `buf` before it would grow beyond this.
    cap: usize,
    pushed: usize,
    last: f64,
    /// Outputs emitted so far (`out` may have been drained by a consumer).
    emitted: usize,
    /// Outputs taken out of `out` by [`Self::drain_out`].
    drained: usize,
    out: Vec<f64>,
    /// For a mostly-zero input (the tacho's low level): the padded-signal index ranges
    /// [start, end) of its non-zero samples still in a window, so zero chunks are skipped.
    pub(crate) nonzero: Option<VecDeque<(isize, isize)>>,
}

impl StreamDecimator {
    pub(crate) fn new(
        taps: Rc<[f64]>,
        factor: usize,
        centre: isize,
        capacity: usize,
    ) -> StreamDecimator {
        let len = taps.len();
        let half = (len - 1) / 2;
        let cap = len + DEC_SLACK_OUTPUTS * factor;
        StreamDecimator {
            taps,
            factor,
            half,
            centre,
            buf: Vec::with_capacity(cap),
            base: (centre - half as isize).min(0),
            fill: None,
            ready_len: 0,
            cap,
            pushed: 0,
            last: 0.0,
            emitted: 0,
            drained: 0,
            out: Vec::with_capacity(capacity),
            nonzero: None,
        }
    }

    /// Index in `buf` of the first input of output k's window (k·factor + centre − half).
    #[inline]
    fn window_start(&self, k: usize) -> usize {
        ((k * self.factor) as isize + self.centre - self.half as isize - self.base) as usize
    }

    /// `buf.len()` at which outputs `k … k + DEC_BATCH − 1` all have their windows.
    #[inline]
    fn ready_len_for(&self, k: usize) -> usize {
        self.window_start(k + DEC_BATCH - 1) + self.taps.len()
    }

    #[inline]
    fn push(&mut self, x: f64) {
        if self.pushed == 0 {
            self.start(x);
        }
        if x != 0.0
            && let Some(runs) = &mut self.nonzero
        {
            let v = self.base + self.buf.len() as isize;
            match runs.back_mut() {
                Some(r) if r.1 == v => r.1 += 1,
                _ => runs.push_back((v, v + 1)),
            }
        }
        self.buf.push(x);
        self.pushed += 1;
        self.last = x;
        if self.buf.len() == self.ready_len {
            self.emit_batch();
        }
    }

    /// Fills the left edge extension before the first sample.
    #[cold]
    fn start(&mut self, x: f64) {
        let e = self.fill.unwrap_or(x);
        self.buf
            .extend(std::iter::repeat_n(e, (-self.base) as usize));
        if e != 0.0
            && let Some(runs) = &mut self.nonzero
        {
            runs.push_back((self.base, 0));
        }
        self.ready_len = self.ready_len_for(0);
    }

    /// Emits the next `DEC_BATCH` outputs (their windows are in `buf`).
    #[inline(never)]
    fn emit_batch(&mut self) {
        let k = self.emitted;
        let s = self.window_start(k);
        let nc = self.taps.len() / 4;
        let y = match &mut self.nonzero {
            None => dot_batch(&self.taps, &self.buf[s..], self.factor, &[(0, nc)]),
            Some(runs) => {
                // Chunks that meet a non-zero run in any of the four windows.
                let a0 = self.base + s as isize;
                while runs.front().is_some_and(|r| r.1 <= a0) {
                    runs.pop_front();
                }
                let span = 3 * self.factor as isize;
                let mut ranges: Vec<(usize, usize)> = Vec::with_capacity(runs.len());
                for &(r0, r1) in runs.iter() {
                    let lo = ((r0 - a0 - span - 4).div_euclid(4) + 1).max(0) as usize;
                    let hi = ((r1 - a0 + 3).div_euclid(4)).clamp(0, nc as isize) as usize;
                    if lo >= hi {
                        continue;
                    }
                    match ranges.last_mut() {
                        Some(last) if lo <= last.1 => last.1 = last.1.max(hi),
                        _ => ranges.push((lo, hi)),
                    }
                }
                dot_batch(&self.taps, &self.buf[s..], self.factor, &ranges)
            }
        };
        self.out.extend_from_slice(&y);
        let k = k + DEC_BATCH;
        self.emitted = k;
        let mut ready = self.ready_len_for(k);
        if ready > self.cap {
            let drop = self.window_start(k);
            self.buf.drain(..drop);
            self.base += drop as isize;
            ready -= drop;
        }
        self.ready_len = ready;
    }

    /// Pads with the last sample and emits one output (its window may need padding).
    fn emit_one_padded(&mut self) {
        let s = self.window_start(self.emitted);
        let end = s + self.taps.len();
        while self.buf.len() < end {
            self.buf.push(self.last);
        }
        let y = dot(&self.taps, &self.buf[s..end]);
        self.out.push(y);
        self.emitted += 1;
    }

    /// Pads with the last sample until every output centred inside the signal is emitted.
    fn finish(mut self) -> Vec<f64> {
        let n = self.pushed;
        if n == 0 {
            return Vec::new();
        }
        let want = n.div_ceil(self.factor);
        while self.emitted < want {
            self.emit_one_padded();
        }
        self.out.truncate(want.saturating_sub(self.drained));
        self.out
    }

    /// Moves the outputs emitted so far onto `dst` ([`Self::finish`] then returns the rest).
    pub(crate) fn drain_out(&mut self, dst: &mut Vec<f64>) {
        self.drained += self.out.len();
        dst.extend_from_slice(&self.out);
        self.out.clear();
    }
}

/// Two-stage streaming decimator ([`TwoStageFir`]) of the edge-extended signal: the first
/// stage also emits the intermediate samples left of the start whose windows reach the signal,
/// those further left are the extension value through the first stage; at the end the input is
/// extended with its last sample.
#[derive(Debug, Clone)]
pub(crate) struct CascadeDecimator {
    first: StreamDecimator,
    second: StreamDecimator,
    factor: usize,
}

impl CascadeDecimator {
    pub(crate) fn new(fir: &TwoStageFir, capacity: usize) -> CascadeDecimator {
        let (f1, f2) = (&fir.first, &fir.second);
        // Intermediate samples m ≥ −m0 have windows that reach input 0.
        let m0 = ((f1.taps.len() - 1) / 2 / f1.factor) as isize;
        CascadeDecimator {
            first: StreamDecimator::new(
                f1.taps.as_slice().into(),
                f1.factor,
                -m0 * f1.factor as isize,
                2 * DEC_BATCH,
            ),
            second: StreamDecimator::new(f2.taps.as_slice().into(), f2.factor, m0, capacity),
            factor: fir.factor(),
        }
    }

    #[inline]
    fn push(&mut self, x: f64) {
        if self.first.pushed == 0 {
            // The intermediate value of a window wholly in the left extension.
            let w = vec![x; self.first.taps.len()];
            self.second.fill = Some(dot(&self.first.taps, &w));
        }
        self.first.push(x);
        if !self.first.out.is_empty() {
            for i in 0..self.first.out.len() {
                let v = self.first.out[i];
                self.second.push(v);
            }
            self.first.out.clear();
        }
    }

    fn finish(mut self) -> Vec<f64> {
        let n = self.first.pushed;
        if n == 0 {
            return Vec::new();
        }
        let want = n.div_ceil(self.factor);
        while self.second.emitted < want {
            self.first.emit_one_padded();
            for i in 0..self.first.out.len() {
                let v = self.first.out[i];
                self.second.push(v);
            }
            self.first.out.clear();
        }
        self.second
            .out
            .truncate(want.saturating_sub(self.second.drained));
        self.second.out
    }
}

/// One channel's decimator: the exact single stage, or the cheaper cascade (lean signatures).
#[derive(Debug, Clone)]
pub(crate) enum Decimator {
    Single(StreamDecimator),
    Cascade(Box<CascadeDecimator>),
}

impl Decimator {
    #[inline]
    pub(crate) fn push(&mut self, x: f64) {
        match self {
            Decimator::Single(d) => d.push(x),
            Decimator::Cascade(d) => d.push(x),
        }
    }

    pub(crate) fn finish(self) -> Vec<f64> {
        match self {
            Decimator::Single(d) => d.finish(),
            Decimator::Cascade(d) => d.finish(),
        }
    }

    /// Moves the outputs ready so far onto `dst`; [`Self::finish`] then returns the rest.
    pub(crate) fn drain_out(&mut self, dst: &mut Vec<f64>) {
        match self {
            Decimator::Single(d) => d.drain_out(dst),
            Decimator::Cascade(d) => d.second.drain_out(dst),
        }
    }
}

/// Four dot products of `taps` with the windows `x[b·stride ..][.. taps.len()]`, b = 0 … 3, each
/// with exactly the arithmetic of [`dot`] (four lane sums in order, then the remainder); the 16
/// lane sums are independent chains. Only the 4-tap chunks in `chunk_ranges` (ascending,
/// disjoint) are summed: a chunk left out must be zero in all four windows, whose products
/// (±0) would leave every lane sum as it is (a lane sum that starts at +0 is never −0).
#[inline]
fn dot_batch(
    taps: &[f64],
    x: &[f64],
    stride: usize,
    chunk_ranges: &[(usize, usize)],
) -> [f64; DEC_BATCH] {
    let n = taps.len();
    let w0 = &x[..n];
    let w1 = &x[stride..stride + n];
    let w2 = &x[2 * stride..2 * stride + n];
    let w3 = &x[3 * stride..3 * stride + n];
    let mut acc = [[0.0f64; 4]; DEC_BATCH];
    for &(j0, j1) in chunk_ranges {
        let r = 4 * j0..4 * j1;
        let chunks = taps[r.clone()]
            .chunks_exact(4)
            .zip(w0[r.clone()].chunks_exact(4))
            .zip(w1[r.clone()].chunks_exact(4))
            .zip(w2[r.clone()].chunks_exact(4))
            .zip(w3[r].chunks_exact(4));
        for ((((t, v0), v1), v2), v3) in chunks {
            for l in 0..4 {
                acc[0][l] += t[l] * v0[l];
                acc[1][l] += t[l] * v1[l];
                acc[2][l] += t[l] * v2[l];
                acc[3][l] += t[l] * v3[l];
            }
        }
    }
    let nc = 4 * (n / 4);
    let w = [w0, w1, w2, w3];
    std::array::from_fn(|b| {
        let a = &acc[b];
        let mut s = (a[0] + a[1]) + (a[2] + a[3]);
        for (t, v) in taps[nc..].iter().zip(&w[b][nc..]) {
            s += t * v;
        }
        s
    })
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// A fractional delay line at the model rate (linear interpolation); zero before the start.
#[derive(Debug, Clone)]
pub(crate) struct DelayLine {
    buf: Vec<f64>,
    pos: usize,
    whole: usize,
    frac: f64,
    pushed: usize,
}

impl DelayLine {
    pub(crate) fn new(delay_steps: f64) -> DelayLine {
        let whole = delay_steps.floor() as usize;
        DelayLine {
            buf: vec![0.0; whole + 2],
            pos: 0,
            whole,
            frac: delay_steps - whole as f64,
            pushed: 0,
        }
    }

    /// Pushes x(n) and returns x(n − delay).
    #[inline]
    pub(crate) fn step(&mut self, x: f64) -> f64 {
        let n = self.buf.len();
        self.buf[self.pos] = x;
        // back ≤ whole + 1 < n: one conditional wrap instead of an integer division.
        let at = |back: usize, buf: &[f64], pos: usize, pushed: usize| -> f64 {
            if back > pushed {
                0.0
            } else if pos >= back {
                buf[pos - back]
            } else {
                buf[pos + n - back]
            }
        };
        let a = at(self.whole, &self.buf, self.pos, self.pushed);
        let b = at(self.whole + 1, &self.buf, self.pos, self.pushed);
        self.pos += 1;
        if self.pos == n {
            self.pos = 0;
        }
        self.pushed += 1;
        a + self.frac * (b - a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::resample::AntiAliasFir;

    #[test]
    fn streaming_decimator_matches_whole_signal_decimate() {
        let fir = AntiAliasFir::for_factor(50);
        for n in [1usize, 49, 50, 51, 3000, 12_345] {
            let x: Vec<f64> = (0..n)
                .map(|i| (i as f64 * 0.013).sin() + 0.3 * (i as f64 * 0.41).cos() + 2.0)
                .collect();
            let want = fir.decimate(&x);
            let mut d = StreamDecimator::new(fir.taps.as_slice().into(), fir.factor, 0, want.len());
            for &v in &x {
                d.push(v);
            }
            let got = d.finish();
            assert_eq!(got.len(), want.len(), "n = {n}");
            for (a, b) in got.iter().zip(&want) {
                assert!((a - b).abs() < 1e-12, "n = {n}: {a} vs {b}");
            }
        }
    }

    /// The decimator before batching: one [`dot`] per output over the edge-extended signal.
    fn reference_decimate(taps: &[f64], factor: usize, x: &[f64]) -> Vec<f64> {
        let half = (taps.len() - 1) / 2;
        let at = |i: isize| x[i.clamp(0, x.len() as isize - 1) as usize];
        (0..x.len().div_ceil(factor))
            .map(|k| {
                let c = (k * factor) as isize;
                let w: Vec<f64> = (c - half as isize..=c + half as isize).map(at).collect();
                dot(taps, &w)
            })
            .collect()
    }

    #[test]
    fn batched_decimator_is_bit_identical_to_one_dot_per_output() {
        for factor in [25usize, 50] {
            let fir = AntiAliasFir::for_factor(factor);
            for n in [1usize, 24, 25, 26, 3000, 12_345, 40_000] {
                let smooth: Vec<f64> = (0..n)
                    .map(|i| (i as f64 * 0.0137).sin() + 0.3 * (i as f64 * 0.41).cos() + 2.0)
                    .collect();
                // A pulse train with exact zeros (the tacho's skip path), starting high or low.
                let pulses = |phase: usize| -> Vec<f64> {
                    (0..n)
                        .map(|i| match (i + phase) % 1000 {
                            0..=399 => 5.0 - 1e-3 * (i % 7) as f64,
                            400 => 2.5,
                            _ => 0.0,
                        })
                        .collect()
                };
                for (x, sparse) in [(smooth, false), (pulses(0), true), (pulses(500), true)] {
                    let mut d = StreamDecimator::new(fir.taps.as_slice().into(), factor, 0, 0);
                    if sparse {
                        d.nonzero = Some(VecDeque::new());
                    }
                    for &v in &x {
                        d.push(v);
                    }
                    let got = d.finish();
                    let want = reference_decimate(&fir.taps, factor, &x);
                    assert_eq!(got.len(), want.len(), "n = {n}");
                    for (k, (a, b)) in got.iter().zip(&want).enumerate() {
                        assert_eq!(a.to_bits(), b.to_bits(), "{factor}, n = {n}, k = {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn cascade_decimator_follows_the_single_stage_to_its_passband_match() {
        // A 300 Hz + 1.5 kHz tone pair at 100 kHz, decimated by 25: the cascade and the single
        // stage differ by their gain difference there (≤ 4e-6, see TwoStageFir), edges included.
        let (factor, fs) = (25usize, 100_000.0);
        let fir = AntiAliasFir::for_factor(factor);
        let two = TwoStageFir::for_factor(factor).expect("25 = 5 × 5");
        let x: Vec<f64> = (0..60_000)
            .map(|i| {
                let t = i as f64 / fs;
                1.0 + (2.0 * PI * 300.0 * t).sin() + 0.5 * (2.0 * PI * 1500.0 * t).cos()
            })
            .collect();
        let want = reference_decimate(&fir.taps, factor, &x);
        let mut d = CascadeDecimator::new(&two, 0);
        for &v in &x {
            d.push(v);
        }
        let got = d.finish();
        assert_eq!(got.len(), want.len());
        let err = got
            .iter()
            .zip(&want)
            .fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
        assert!(err < 1e-5, "{err:e}");
    }

    #[test]
    fn delay_line_delays_by_a_fractional_number_of_steps() {
        let mut d = DelayLine::new(2.25);
        let out: Vec<f64> = (0..8).map(|i| d.step(i as f64)).collect();
        // x(n) = n, so x(n − 2.25) = n − 2.25 once the signal has arrived; zero before the start.
        assert_eq!(out[0], 0.0);
        for (n, y) in out.iter().enumerate().skip(3) {
            assert!((y - (n as f64 - 2.25)).abs() < 1e-12, "{n}: {y}");
        }
    }

    #[test]
    fn mode_filter_accelerance_tends_to_one_over_modal_mass() {
        // Far above resonance a/F → 1/m: a step in F gives an acceleration jump of 1/m.
        let mut f = mode_filter(1000.0, 0.03, 4.0, 5e-6);
        let [a, _] = f.step(1.0);
        assert!((a - 0.25).abs() < 0.01, "{a}");
    }
}
