//! The bench tachometer's signal: a jittered TTL pulse train from the pinion's shaft angle,
//! rendered as the box average of the ideal pulse train over each model step (so sub-step edge
//! times survive the decimation).

use std::collections::VecDeque;
use std::f64::consts::PI;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::bench::housing::TachoSensor;

/// Tacho edges are rendered this many model steps late, so a jittered edge may move up to
/// (delay − ½) steps either way.
const TACHO_RENDER_DELAY: usize = 2;

/// Renders a jittered TTL pulse train from the shaft angle, as box averages over each step.
pub(super) struct TachoRenderer {
    ppr: f64,
    duty: f64,
    high: f64,
    jitter_s: f64,
    clamp_s: f64,
    h: f64,
    phase0: f64,
    prev_cycles: Option<f64>,
    /// Pending edges (time s, level after), time-ordered.
    edges: VecDeque<(f64, f64)>,
    level: f64,
    rendered: usize,
    rng: ChaCha8Rng,
}

impl TachoRenderer {
    /// The renderer of `sensor` at model step `h`, s; `phase0` is the pulse phase at the start
    /// (fraction of a pulse period), `rng` draws the edge jitter.
    pub(super) fn new(sensor: &TachoSensor, h: f64, phase0: f64, rng: ChaCha8Rng) -> TachoRenderer {
        TachoRenderer {
            ppr: f64::from(sensor.pulses_per_rev),
            duty: sensor.duty,
            high: sensor.high_v,
            jitter_s: sensor.jitter_rms_us * 1e-6,
            clamp_s: (TACHO_RENDER_DELAY as f64 - 0.5) * h,
            h,
            phase0,
            prev_cycles: None,
            edges: VecDeque::new(),
            level: 0.0,
            rendered: 0,
            rng,
        }
    }

    /// Samples rendered so far.
    pub(super) fn rendered(&self) -> usize {
        self.rendered
    }

    fn cycles(&self, theta_rel: f64) -> f64 {
        theta_rel / (2.0 * PI) * self.ppr + self.phase0
    }

    fn level_at_cycles(&self, c: f64) -> f64 {
        if c.rem_euclid(1.0) < self.duty {
            self.high
        } else {
            0.0
        }
    }

    fn jitter(&mut self) -> f64 {
        if self.jitter_s <= 0.0 {
            return 0.0;
        }
        let z: f64 = self.rng.sample(StandardNormal);
        (z * self.jitter_s).clamp(-self.clamp_s, self.clamp_s)
    }

    fn insert(&mut self, t: f64, level: f64) {
        let i = self.edges.iter().position(|&(te, _)| te > t);
        match i {
            Some(i) => self.edges.insert(i, (t, level)),
            None => self.edges.push_back((t, level)),
        }
    }

    /// Feeds the angle at bench sample j (time j·h); returns the rendered value of sample
    /// j − TACHO_RENDER_DELAY once available.
    pub(super) fn step(&mut self, j: usize, theta_rel: f64) -> Option<f64> {
        let c = self.cycles(theta_rel);
        match self.prev_cycles {
            None => self.level = self.level_at_cycles(c),
            Some(cp) if c > cp => {
                let t_prev = (j - 1) as f64 * self.h;
                // Rising edges at integers, falling edges at integer + duty.
                for (offset, level) in [(0.0, self.high), (self.duty, 0.0)] {
                    let (a, b) = (cp - offset, c - offset);
                    let mut m = a.floor() + 1.0;
                    while m <= b {
                        let frac = (m - a) / (b - a);
                        let t = t_prev + frac * self.h + self.jitter();
                        self.insert(t, level);
                        m += 1.0;
                    }
                }
            }
            Some(_) => {}
        }
        self.prev_cycles = Some(c);
        if j >= TACHO_RENDER_DELAY {
            Some(self.render_next())
        } else {
            None
        }
    }

    /// Box average over [t_i − h/2, t_i + h/2] of sample i = `rendered`.
    pub(super) fn render_next(&mut self) -> f64 {
        let t_i = self.rendered as f64 * self.h;
        let (lo, hi) = (t_i - 0.5 * self.h, t_i + 0.5 * self.h);
        let mut acc = 0.0;
        let mut t = lo;
        while let Some(&(te, lv)) = self.edges.front() {
            if te > hi {
                break;
            }
            let te_c = te.max(lo);
            acc += self.level * (te_c - t);
            t = te_c;
            self.level = lv;
            self.edges.pop_front();
        }
        acc += self.level * (hi - t);
        self.rendered += 1;
        acc / self.h
    }
}
