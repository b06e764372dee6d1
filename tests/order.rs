//! Tacho, angular resampling, order spectrum and TSA gear metrics, checked against closed forms
//! and synthetic signals with known answers.

use axlediag::error::DspError;
use axlediag::{Error, Result};
use std::f64::consts::PI;

use approx::assert_relative_eq;
use axlediag::dsp::order::{
    AngleSignal, OrderSet, OrderSpectrum, OrderValue, OrderWindow, ShaftAngle, amplitude_at_order,
    angular_resample, min_samples_per_rev, order_amplitudes, order_spectrum, time_resample,
};
use axlediag::dsp::tacho::{
    TachoOptions, analyze_pulse_times, analyze_tacho, detect_edges, estimate_speed_from_vibration,
    mean_speed_rpm, speed_profile,
};
use axlediag::dsp::tsa::{
    GearMetricsOptions, Tsa, gear_metrics, gear_signals, na4, tsa, tsa_from_angle,
};
use axlediag::dsp::tsa_gear::{
    GearTeeth, SINC_HALF_WIDTH, gear_shaft_revs, gear_shaft_samples_per_rev, tsa_gear_shaft,
};

use proptest::prelude::*;

const FS: f64 = 4000.0;

/// xorshift64* with Box–Muller normals; fixed seeds make every test reproducible.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((v >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

/// Linear speed ramp: rpm(t) = r0 + a·t.
#[derive(Clone, Copy)]
struct Ramp {
    r0: f64,
    a: f64,
}

impl Ramp {
    fn new(r0: f64, r1: f64, dur_s: f64) -> Self {
        Self {
            r0,
            a: (r1 - r0) / dur_s,
        }
    }
    fn rpm(&self, t: f64) -> f64 {
        self.r0 + self.a * t
    }
    fn revs(&self, t: f64) -> f64 {
        (self.r0 * t + 0.5 * self.a * t * t) / 60.0
    }
    fn time_at(&self, revs: f64) -> f64 {
        if self.a == 0.0 {
            return 60.0 * revs / self.r0;
        }
        (-self.r0 + (self.r0 * self.r0 + 2.0 * self.a * 60.0 * revs).sqrt()) / self.a
    }
}

/// TTL tacho (0/5 V, 50 % duty) whose edges are linear ramps of `RISE_S` centred on the true
/// pulse times, as after the DAQ's anti-alias filter.
const RISE_S: f64 = 0.75e-3;

fn render_tacho(pulses: &[f64], n: usize) -> Vec<f64> {
    let mut v = vec![0.0; n];
    for (k, &t0) in pulses.iter().enumerate() {
        let period = pulses
            .get(k + 1)
            .map_or(pulses[k] - pulses[k.saturating_sub(1)], |t| t - t0);
        let tf = t0 + 0.5 * period;
        let i0 = ((t0 - RISE_S) * FS).floor().max(0.0) as usize;
        let i1 = (((tf + RISE_S) * FS).ceil() as usize).min(n);
        for (i, vi) in v.iter_mut().enumerate().take(i1).skip(i0) {
            let t = i as f64 / FS;
            let rise = ((t - t0) / RISE_S + 0.5).clamp(0.0, 1.0);
            let fall = (0.5 - (t - tf) / RISE_S).clamp(0.0, 1.0);
            *vi = f64::max(*vi, 5.0 * rise.min(fall));
        }
    }
    v
}

/// Pulse times of a ramp: pulse k at angle (k + 0.5) / ppr rev, up to `dur_s`.
fn ramp_pulses(ramp: Ramp, ppr: u32, dur_s: f64) -> Vec<f64> {
    (0..)
        .map(|k| ramp.time_at((k as f64 + 0.5) / f64::from(ppr)))
        .take_while(|&t| t < dur_s - 0.05)
        .collect()
}

/// Tacho with missing pulses (`drop`), a contact bounce right after the edge of pulse `bounce`
/// and a spurious pulse in the low phase after pulse `spurious`.
fn faulty_tacho(
    truth: &[f64],
    drop: &[usize],
    bounce: usize,
    spurious: usize,
    n: usize,
) -> Vec<f64> {
    let shown: Vec<f64> = truth
        .iter()
        .enumerate()
        .filter(|(k, _)| !drop.contains(k))
        .map(|(_, &t)| t)
        .collect();
    let mut v = render_tacho(&shown, n);
    let mut zero = |from_s: f64, len_s: f64| {
        let i0 = (from_s * FS).ceil() as usize;
        let i1 = ((from_s + len_s) * FS).floor() as usize;
        v[i0..=i1].iter_mut().for_each(|s| *s = 0.0);
    };
    // Bounce: the line drops to 0 for 0.5 ms at 20 % of the period, then rises again.
    let p = truth[bounce + 1] - truth[bounce];
    zero(truth[bounce] + 0.2 * p, 0.5e-3);
    let mut v2 = v;
    // Spurious pulse: 0.5 ms high at 70 % of the period (low phase).
    let p = truth[spurious + 1] - truth[spurious];
    let t_s = truth[spurious] + 0.7 * p;
    let i0 = (t_s * FS).ceil() as usize;
    v2[i0..i0 + 2].iter_mut().for_each(|s| *s = 5.0);
    v2
}

fn check_ramp_tacho(ppr: u32, drop: &[usize], bounce: usize, spurious: usize) -> Result<()> {
    let dur = 5.0;
    let ramp = Ramp::new(1000.0, 3000.0, dur);
    let truth = ramp_pulses(ramp, ppr, dur);
    let n = (dur * FS) as usize;
    let x = faulty_tacho(&truth, drop, bounce, spurious, n);
    let opts = TachoOptions {
        pulses_per_rev: ppr,
        ..TachoOptions::default()
    };
    let res = analyze_tacho(&x, FS, &opts)?;
    assert!(res.repaired);
    assert_eq!(res.glitches.len(), 2, "glitches {:?}", res.glitches);
    assert_eq!(res.pulse_times_s.len(), truth.len());
    for (a, b) in res.pulse_times_s.iter().zip(&truth) {
        assert!((a - b).abs() < 2e-6, "pulse at {a} s vs true {b} s");
    }
    for (t_mid, rpm) in &res.speed_rpm_per_rev {
        let want = ramp.rpm(*t_mid);
        assert!(
            (rpm - want).abs() / want <= 1e-3,
            "speed {rpm} rpm at {t_mid} s vs true {want} rpm"
        );
    }
    Ok(())
}

#[test]
fn ramp_tacho_1ppr_with_missing_and_glitch_pulses_reads_speed_within_0p1_percent() -> Result<()> {
    let drop = [40, 80, 81];
    check_ramp_tacho(1, &drop, 60, 120)?;
    let ramp = Ramp::new(1000.0, 3000.0, 5.0);
    let truth = ramp_pulses(ramp, 1, 5.0);
    let x = faulty_tacho(&truth, &drop, 60, 120, 20000);
    let res = analyze_tacho(&x, FS, &TachoOptions::default())?;
    assert_eq!(res.missing_pulses.len(), 2);
    assert_eq!(res.missing_pulses[0].count, 1);
    assert_eq!(res.missing_pulses[1].count, 2);
    assert!(res.missing_pulses.iter().all(|m| m.repaired));
    assert!((res.missing_pulses[0].at_s - truth[39]).abs() < 1e-5);
    assert!((res.missing_pulses[1].at_s - truth[79]).abs() < 1e-5);
    Ok(())
}

#[test]
fn ramp_tacho_6ppr_with_missing_and_glitch_pulses_reads_speed_within_0p1_percent() -> Result<()> {
    // 6 pulses/rev: 300 Hz at 3000 rpm, 13 samples per pulse at 4 kHz. (60 pulses/rev would be
    // 3 kHz at 3000 rpm: fewer than 2 samples per pulse, not resolvable at 4 kHz.)
    check_ramp_tacho(6, &[100, 400, 401, 402], 250, 300)
}

#[test]
fn ramp_tacho_reports_missing_pulse_counts_at_6ppr() -> Result<()> {
    let ramp = Ramp::new(1000.0, 3000.0, 5.0);
    let truth = ramp_pulses(ramp, 6, 5.0);
    let x = faulty_tacho(&truth, &[100, 400, 401, 402], 250, 300, 20000);
    let opts = TachoOptions {
        pulses_per_rev: 6,
        ..TachoOptions::default()
    };
    let res = analyze_tacho(&x, FS, &opts)?;
    let counts: Vec<usize> = res.missing_pulses.iter().map(|m| m.count).collect();
    assert_eq!(counts, vec![1, 3]);
    assert_relative_eq!(mean_speed_rpm(&res)?, 2000.0, max_relative = 0.01);
    Ok(())
}

#[test]
fn sixty_pulses_per_rev_at_1600_rpm_and_4_khz_is_speed_too_high() {
    // 60 × 1600 / 60 = 1600 pulses/s: 2.5 samples per pulse at 4 kHz.
    let x: Vec<f64> = (0..4000)
        .map(|i| {
            if (1600.0 * i as f64 / FS).fract() < 0.5 {
                5.0
            } else {
                0.0
            }
        })
        .collect();
    let opts = TachoOptions {
        pulses_per_rev: 60,
        ..TachoOptions::default()
    };
    match analyze_tacho(&x, FS, &opts) {
        Err(Error::Dsp(DspError::SpeedTooHigh {
            speed_rpm, max_rpm, ..
        })) => {
            assert_relative_eq!(speed_rpm, 1600.0, max_relative = 0.25);
            assert_relative_eq!(max_rpm, 1000.0, epsilon = 1e-9);
        }
        other => panic!("expected SpeedTooHigh, got {other:?}"),
    }
}

#[test]
fn non_integer_gap_is_reported_but_not_repaired() -> Result<()> {
    let mut t: Vec<f64> = (0..=10).map(|k| k as f64 * 0.01).collect();
    t.extend((0..10).map(|k| 0.125 + k as f64 * 0.01));
    let res = analyze_pulse_times(&t, 1)?;
    assert_eq!(res.missing_pulses.len(), 1);
    let m = &res.missing_pulses[0];
    assert!(!m.repaired);
    assert_relative_eq!(m.gap_s, 0.025, epsilon = 1e-12);
    assert_relative_eq!(m.at_s, 0.1, epsilon = 1e-12);
    assert_eq!(res.pulse_times_s.len(), t.len());
    assert!(!res.repaired);
    Ok(())
}

#[test]
fn flat_tacho_channel_is_no_tacho_pulses() {
    let x = vec![1.0; 4000];
    assert!(matches!(
        detect_edges(&x, FS, &TachoOptions::default()),
        Err(Error::Dsp(DspError::NoTachoPulses { .. }))
    ));
    let opts = TachoOptions {
        threshold_low: Some(2.0),
        threshold_high: Some(3.0),
        channel: "tacho1".into(),
        ..TachoOptions::default()
    };
    let noise: Vec<f64> = (0..4000).map(|i| (i as f64 * 0.37).sin()).collect();
    match detect_edges(&noise, FS, &opts) {
        Err(Error::Dsp(DspError::NoTachoPulses { channel, .. })) => {
            assert_eq!(channel, "tacho1")
        }
        other => panic!("expected NoTachoPulses, got {other:?}"),
    }
}

#[test]
fn two_pulses_are_too_few_revolutions() {
    let x = render_tacho(&[0.1, 0.2], 4000);
    assert!(matches!(
        analyze_tacho(&x, FS, &TachoOptions::default()),
        Err(Error::Dsp(DspError::TooFewRevolutions { needed: 2, .. }))
    ));
}

#[test]
fn speed_profile_follows_ramp() -> Result<()> {
    let ramp = Ramp::new(1000.0, 3000.0, 5.0);
    let res = analyze_pulse_times(&ramp_pulses(ramp, 1, 5.0), 1)?;
    let prof = speed_profile(&res, 100.0)?;
    let (t_first, t_last) = (
        res.speed_rpm_per_rev[0].0,
        res.speed_rpm_per_rev.last().map_or(0.0, |s| s.0),
    );
    for &(t, rpm) in prof.iter().filter(|(t, _)| *t > t_first && *t < t_last) {
        assert_relative_eq!(rpm, ramp.rpm(t), max_relative = 1e-3);
    }
    Ok(())
}

#[test]
fn speed_from_mesh_tone_is_within_0p1_percent() -> Result<()> {
    let rpm = 2304.0;
    let mut rng = Rng(7);
    let f = 9.0 * rpm / 60.0;
    let x: Vec<f64> = (0..8000)
        .map(|i| (2.0 * PI * f * i as f64 / FS).sin() + 0.3 * rng.normal())
        .collect();
    let est = estimate_speed_from_vibration(&x, FS, 9.0, 2200.0, 0.1)?;
    assert!(est.estimated);
    assert!(
        (est.speed_rpm - rpm).abs() / rpm < 1e-3,
        "{}",
        est.speed_rpm
    );
    assert!(matches!(
        estimate_speed_from_vibration(&x, FS, 36.0, 3686.0, 0.05),
        Err(Error::Dsp(DspError::SpeedTooHigh { .. }))
    ));
    Ok(())
}

/// Signal and revolution times for θ(t) given by a ramp, with one order-`order` component.
fn ramp_signal(ramp: Ramp, dur_s: f64, order: f64, amp: f64) -> (Vec<f64>, Vec<f64>) {
    let n = (dur_s * FS) as usize;
    let x = (0..n)
        .map(|i| amp * (2.0 * PI * order * ramp.revs(i as f64 / FS)).sin())
        .collect();
    let revs_total = ramp.revs((n - 1) as f64 / FS);
    let rev_times = (0..=(revs_total.floor() as usize))
        .map(|k| ramp.time_at(k as f64))
        .collect();
    (x, rev_times)
}

fn peak_of_plain_fft(x: &[f64]) -> Result<f64> {
    // Amplitude-calibrated Hann spectrum of the time signal, via the order code on a 1-"rev" grid.
    let angle = AngleSignal {
        samples_per_rev: x.len(),
        revs: 1,
        data: x.to_vec(),
    };
    let spec = order_spectrum(&angle, OrderWindow::Hann)?;
    Ok(spec.amplitude.iter().copied().fold(0.0, f64::max))
}

#[test]
fn order_9_amplitude_under_10_percent_sweep_is_within_1_percent_after_resampling() -> Result<()> {
    let dur = 4.0;
    let ramp = Ramp::new(1800.0, 2200.0, dur);
    let (x, rev_times) = ramp_signal(ramp, dur, 9.0, 1.0);
    let spr = min_samples_per_rev(FS, &rev_times)?;
    let angle = angular_resample(&x, FS, &rev_times, spr)?;
    let spec = order_spectrum(&angle, OrderWindow::Hann)?;
    let a9 = amplitude_at_order(&spec, 9.0).unwrap_or(0.0);
    assert_relative_eq!(a9, 1.0, max_relative = 0.01);
    // The same component in a plain FFT is smeared over 270..330 Hz.
    let plain = peak_of_plain_fft(&x)?;
    assert!(plain < 0.3, "plain FFT peak {plain}");
    Ok(())
}

#[test]
fn order_9_under_sinusoidal_speed_wobble_is_within_1_percent() -> Result<()> {
    // rpm(t) = 2000 (1 + 0.1 sin(2π t / 2 s)): θ(t) is not a polynomial.
    let rpm = |t: f64| 2000.0 * (1.0 + 0.1 * (PI * t).sin());
    let revs = |t: f64| (2000.0 * t + 2000.0 * 0.1 * (1.0 - (PI * t).cos()) / PI) / 60.0;
    let n = 16000;
    let x: Vec<f64> = (0..n)
        .map(|i| (2.0 * PI * 9.0 * revs(i as f64 / FS)).sin())
        .collect();
    let total = revs((n - 1) as f64 / FS);
    let rev_times: Vec<f64> = (0..=(total.floor() as usize))
        .map(|k| {
            // invert revs(t) = k by bisection
            let (mut lo, mut hi) = (0.0, (n - 1) as f64 / FS);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if revs(mid) < k as f64 {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            0.5 * (lo + hi)
        })
        .collect();
    assert!(rpm(0.5) > 2100.0);
    let angle = angular_resample(&x, FS, &rev_times, 256)?;
    let spec = order_spectrum(&angle, OrderWindow::Hann)?;
    assert_relative_eq!(
        amplitude_at_order(&spec, 9.0).unwrap_or(0.0),
        1.0,
        max_relative = 0.01
    );
    Ok(())
}

#[test]
fn shaft_angle_curve_reproduces_a_linear_speed_ramp_exactly() -> Result<()> {
    // 1000 -> 3000 rpm in 5 s; a piecewise-linear angle would be off by up to 3e-3 rev mid-revolution.
    let ramp = Ramp::new(1000.0, 3000.0, 5.0);
    let rev_times: Vec<f64> = (0..160).map(|k| ramp.time_at(k as f64)).collect();
    let curve = ShaftAngle::from_rev_times(&rev_times)?;
    for k in 0..159 {
        for frac in [0.25, 0.5, 0.75] {
            let t = rev_times[k] + frac * (rev_times[k + 1] - rev_times[k]);
            assert!(
                (curve.revs_at(t) - ramp.revs(t)).abs() < 1e-9,
                "rev {k} + {frac}"
            );
            let th = k as f64 + frac;
            assert!((curve.time_at(th) - ramp.time_at(th)).abs() < 1e-9);
        }
    }
    Ok(())
}

#[test]
fn too_coarse_angle_grid_is_angular_aliasing() -> Result<()> {
    let ramp = Ramp::new(1311.0, 1311.0, 2.0);
    let (x, rev_times) = ramp_signal(ramp, 2.0, 9.0, 1.0);
    match angular_resample(&x, FS, &rev_times, 64) {
        Err(Error::Dsp(DspError::AngularAliasing {
            needed_samples_per_rev,
            ..
        })) => assert_eq!(needed_samples_per_rev, 184), // 4000 / 21.85 Hz = 183.07
        other => panic!("expected AngularAliasing, got {other:?}"),
    }
    assert!(matches!(
        angular_resample(&x, FS, &rev_times[..2], 256),
        Err(Error::Dsp(DspError::TooFewRevolutions {
            needed: 2,
            got: 1
        }))
    ));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn constant_speed_round_trip_through_angle_is_near_lossless(
        rpm in 1000.0..3000.0_f64,
        comps in proptest::collection::vec((0.5..20.0_f64, 0.1..2.0_f64, 0.0..std::f64::consts::TAU), 1..4),
    ) {
        let f_r = rpm / 60.0;
        // keep every component below 0.1·fs (400 Hz)
        let comps: Vec<(f64, f64, f64)> = comps.into_iter().filter(|c| c.0 * f_r < 400.0).collect();
        prop_assume!(!comps.is_empty());
        let n = 6000;
        let x: Vec<f64> = (0..n).map(|i| {
            let t = i as f64 / FS;
            comps.iter().map(|(o, a, p)| a * (2.0 * PI * o * f_r * t + p).sin()).sum()
        }).collect();
        let revs = ((n - 1) as f64 / FS * f_r).floor() as usize;
        let rev_times: Vec<f64> = (0..=revs).map(|k| k as f64 / f_r).collect();
        let spr = min_samples_per_rev(FS, &rev_times).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let angle = angular_resample(&x, FS, &rev_times, spr).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let back = time_resample(&angle, FS, &rev_times).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let scale: f64 = comps.iter().map(|c| c.1).sum();
        let m = back.data.len();
        for (k, v) in back.data.iter().enumerate().take(m - 10).skip(10) {
            let i = back.first_sample + k;
            prop_assert!((v - x[i]).abs() <= 2e-3 * scale, "sample {} : {} vs {}", i, v, x[i]);
        }
    }
}

fn constant_speed_spectrum(rpm: f64, revs: usize, comps: &[(f64, f64)]) -> Result<OrderSpectrum> {
    let f_r = rpm / 60.0;
    let dur = (revs as f64 + 0.5) / f_r;
    let n = (dur * FS) as usize;
    let x: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / FS;
            comps
                .iter()
                .map(|(o, a)| a * (2.0 * PI * o * f_r * t).sin())
                .sum()
        })
        .collect();
    let rev_times: Vec<f64> = (0..=revs).map(|k| k as f64 / f_r).collect();
    let spr = min_samples_per_rev(FS, &rev_times)?;
    order_spectrum(
        &angular_resample(&x, FS, &rev_times, spr)?,
        OrderWindow::Hann,
    )
}

#[test]
fn mesh_4x_at_3686_rpm_and_4_khz_is_above_nyquist_and_mesh_1x_is_a_number() -> Result<()> {
    let spec = constant_speed_spectrum(3686.0, 40, &[(9.0, 0.7), (36.0, 0.2)])?;
    let set = OrderSet {
        z_pinion: 9,
        z_gear: Some(43),
    };
    let table = order_amplitudes(&spec, &set, 3686.0, FS)?;
    let get = |name: &str| table.iter().find(|o| o.name == name).map(|o| o.value);
    match get("mesh_4x") {
        Some(OrderValue::AboveNyquist { freq_hz, limit_hz }) => {
            assert_relative_eq!(freq_hz, 2211.6, epsilon = 1e-9);
            assert_relative_eq!(limit_hz, 1800.0, epsilon = 1e-9);
        }
        other => panic!("mesh_4x should be above Nyquist, got {other:?}"),
    }
    match get("mesh_1x") {
        Some(OrderValue::Amplitude(a)) => assert_relative_eq!(a, 0.7, max_relative = 0.005),
        other => panic!("mesh_1x should be a number, got {other:?}"),
    }
    assert!(matches!(get("mesh_3x"), Some(OrderValue::Amplitude(_))));
    let names: Vec<&str> = table.iter().map(|o| o.name.as_str()).collect();
    for want in [
        "pinion_1x",
        "pinion_2x",
        "gear_1x",
        "mesh_0.5x",
        "mesh_1x",
        "mesh_2x",
        "mesh_3x",
        "mesh_4x",
        "mesh_1x_sb-2",
        "mesh_1x_sb-1",
        "mesh_1x_sb+1",
        "mesh_1x_sb+2",
    ] {
        assert!(names.contains(&want), "missing {want}");
    }
    Ok(())
}

#[test]
fn gear_order_reads_exactly_on_whole_gear_revs_and_within_1_percent_between_bins() -> Result<()> {
    let g = 9.0 / 43.0;
    let on_bin = constant_speed_spectrum(1311.0, 86, &[(g, 0.5), (9.0, 1.0)])?;
    assert_relative_eq!(
        amplitude_at_order(&on_bin, g).unwrap_or(0.0),
        0.5,
        max_relative = 1e-3
    );
    let off_bin = constant_speed_spectrum(1311.0, 100, &[(g, 0.5), (9.0, 1.0)])?;
    assert_relative_eq!(
        amplitude_at_order(&off_bin, g).unwrap_or(0.0),
        0.5,
        max_relative = 0.01
    );
    Ok(())
}

#[test]
fn tsa_reduces_unlocked_noise_by_sqrt_revs() -> Result<()> {
    let rpm = 1311.0;
    let f_r = rpm / 60.0;
    let revs = 64;
    let n = ((revs as f64 + 0.5) / f_r * FS) as usize;
    let mut rng = Rng(42);
    let x: Vec<f64> = (0..n)
        .map(|i| (2.0 * PI * 9.0 * f_r * i as f64 / FS).sin() + 0.5 * rng.normal())
        .collect();
    let rev_times: Vec<f64> = (0..=revs).map(|k| k as f64 / f_r).collect();
    let spr = 256;
    let angle = angular_resample(&x, FS, &rev_times, spr)?;
    let tone = |j: usize| (2.0 * PI * 9.0 * j as f64 / spr as f64).sin();
    let raw_noise = (angle
        .data
        .iter()
        .enumerate()
        .map(|(j, v)| (v - tone(j % spr)).powi(2))
        .sum::<f64>()
        / angle.data.len() as f64)
        .sqrt();
    let avg = tsa(&x, FS, &rev_times, spr)?;
    assert_eq!(avg.revs_averaged, revs);
    let tsa_noise = (avg
        .signal
        .iter()
        .enumerate()
        .map(|(j, v)| (v - tone(j)).powi(2))
        .sum::<f64>()
        / spr as f64)
        .sqrt();
    assert_relative_eq!(
        raw_noise / tsa_noise,
        (revs as f64).sqrt(),
        max_relative = 0.15
    );
    Ok(())
}

fn tsa_of(spr: usize, f: impl Fn(f64) -> f64) -> Tsa {
    Tsa {
        samples_per_rev: spr,
        revs_averaged: 1,
        signal: (0..spr)
            .map(|j| f(2.0 * PI * j as f64 / spr as f64))
            .collect(),
    }
}

#[test]
fn exactly_regular_tsa_has_zero_residual_and_er_is_zero_not_nan() -> Result<()> {
    let t = tsa_of(256, |p| {
        0.2 * p.sin() + 1.0 * (9.0 * p).sin() + 0.3 * (18.0 * p + 0.4).cos()
    });
    let opts = GearMetricsOptions::default();
    let s = gear_signals(&t, 9, &opts)?;
    assert!(s.residual.iter().all(|v| v.abs() < 1e-12));
    let m = gear_metrics(&t, 9, &opts)?;
    assert_eq!(m.er, Some(0.0));
    assert_eq!(m.fm4, None);
    assert_eq!(m.na4, None);
    // No regular content: ER has a zero denominator and says so.
    let only_order_5 = tsa_of(256, |p| (5.0 * p).sin());
    let m = gear_metrics(&only_order_5, 9, &opts)?;
    assert_eq!(m.er, None);
    assert_eq!(m.fm0, None);
    let zeros = tsa_of(256, |_| 0.0);
    let m = gear_metrics(&zeros, 9, &opts)?;
    assert!(m.fm0.is_none() && m.fm4.is_none() && m.er.is_none() && m.slf.is_none());
    Ok(())
}

#[test]
fn fm0_of_pure_single_mesh_tone_is_2() -> Result<()> {
    let t = tsa_of(256, |p| 1.7 * (9.0 * p).cos());
    let m = gear_metrics(&t, 9, &GearMetricsOptions::default())?;
    assert_relative_eq!(m.fm0.unwrap_or(0.0), 2.0, epsilon = 1e-12);
    Ok(())
}

#[test]
fn sine_difference_signal_gives_fm4_1p5_m6a_2p5_m8a_4p375() -> Result<()> {
    // Order 5 is neither regular (shaft 1, 2; mesh 9k) nor a first sideband (8, 10).
    let t = tsa_of(256, |p| (9.0 * p).cos() + 0.4 * (5.0 * p).sin());
    let m = gear_metrics(&t, 9, &GearMetricsOptions::default())?;
    assert_relative_eq!(m.fm4.unwrap_or(0.0), 1.5, epsilon = 1e-9);
    assert_relative_eq!(m.m6a.unwrap_or(0.0), 2.5, epsilon = 1e-9);
    assert_relative_eq!(m.m8a.unwrap_or(0.0), 4.375, epsilon = 1e-9);
    // ER = RMS(0.4 sin) / RMS(cos) = 0.4
    assert_relative_eq!(m.er.unwrap_or(0.0), 0.4, epsilon = 1e-9);
    Ok(())
}

#[test]
fn slf_is_sideband_sum_over_tsa_sigma() -> Result<()> {
    let t = tsa_of(256, |p| {
        (9.0 * p).cos() + 0.1 * (8.0 * p).cos() + 0.2 * (10.0 * p).sin()
    });
    let m = gear_metrics(&t, 9, &GearMetricsOptions::default())?;
    let sigma = ((1.0 + 0.01 + 0.04) / 2.0_f64).sqrt();
    assert_relative_eq!(m.slf.unwrap_or(0.0), 0.3 / sigma, epsilon = 1e-9);
    Ok(())
}

fn noisy_mesh_tsa(seed: u64, impulse: f64) -> Tsa {
    let spr = 4096;
    let mut rng = Rng(seed);
    let tooth = spr / 9;
    let centre = 3 * tooth + tooth / 2;
    let width = tooth as f64 / 12.0;
    Tsa {
        samples_per_rev: spr,
        revs_averaged: 1,
        signal: (0..spr)
            .map(|j| {
                let p = 2.0 * PI * j as f64 / spr as f64;
                let bump = (-0.5 * ((j as f64 - centre as f64) / width).powi(2)).exp();
                (9.0 * p).sin() + 0.1 * rng.normal() + impulse * bump
            })
            .collect(),
    }
}

#[test]
fn fm4_of_gaussian_difference_is_about_3() -> Result<()> {
    let m = gear_metrics(&noisy_mesh_tsa(11, 0.0), 9, &GearMetricsOptions::default())?;
    let fm4 = m.fm4.unwrap_or(0.0);
    assert!((fm4 - 3.0).abs() < 0.3, "FM4 {fm4}");
    Ok(())
}

#[test]
fn fm4_rises_above_4_with_a_one_tooth_impulse() -> Result<()> {
    let m = gear_metrics(&noisy_mesh_tsa(11, 0.8), 9, &GearMetricsOptions::default())?;
    let fm4 = m.fm4.unwrap_or(0.0);
    assert!(fm4 > 4.0, "FM4 {fm4}");
    Ok(())
}

#[test]
fn na4_with_equal_segments_is_the_residual_kurtosis() -> Result<()> {
    let t = noisy_mesh_tsa(5, 0.5);
    let opts = GearMetricsOptions::default();
    let r = gear_signals(&t, 9, &opts)?.residual;
    let single = gear_metrics(&t, 9, &opts)?.na4.unwrap_or(0.0);
    let run = na4(&[r.clone(), r.clone(), r.clone()])?.unwrap_or(0.0);
    assert_relative_eq!(run, single, max_relative = 1e-12);
    // Quieter earlier segments lower the mean variance and raise NA4 by (1/M Σ var_m / var_M)^-2.
    let quiet: Vec<f64> = r.iter().map(|v| 0.5 * v).collect();
    let trend = na4(&[quiet, r.clone()])?.unwrap_or(0.0);
    assert_relative_eq!(trend, single / (0.625_f64 * 0.625), max_relative = 1e-12);
    assert_eq!(na4(&[vec![0.0; 16]])?, None);
    assert!(matches!(na4(&[]), Err(Error::TooShort { .. })));
    assert!(matches!(
        na4(&[vec![0.0; 16], vec![1.0; 8]]),
        Err(Error::InvalidArgument { .. })
    ));
    Ok(())
}

#[test]
fn mesh_harmonics_above_tsa_nyquist_are_skipped_and_listed() -> Result<()> {
    let t = tsa_of(64, |p| (9.0 * p).sin());
    let opts = GearMetricsOptions {
        mesh_harmonics: Some(4),
        ..GearMetricsOptions::default()
    };
    let m = gear_metrics(&t, 9, &opts)?;
    assert_eq!(m.mesh_harmonics_used, vec![1, 2, 3]);
    assert_eq!(m.skipped_mesh_harmonics, vec![4]);
    Ok(())
}

// ------------------------------------------------------------------ gear-shaft TSA

const TEETH: GearTeeth = GearTeeth {
    pinion: 9,
    gear: 43,
};

/// Pinion-angle signal of `revs` pinion revolutions at `spr` samples/rev, sample j = f(θp) at
/// θp = j / spr pinion revolutions.
fn angle_of(spr: usize, revs: usize, mut f: impl FnMut(f64) -> f64) -> AngleSignal {
    AngleSignal {
        samples_per_rev: spr,
        revs,
        data: (0..spr * revs).map(|j| f(j as f64 / spr as f64)).collect(),
    }
}

/// Gear angle (gear revs) of gear-TSA sample `m` of gear revolution `r`: revolution 0 starts at
/// pinion sample `SINC_HALF_WIDTH − 1` (tsa_gear module docs, "Origin").
fn gear_angle(spr: usize, m_per_rev: usize, r: usize, m: usize) -> f64 {
    let z = f64::from(TEETH.pinion) / f64::from(TEETH.gear);
    (SINC_HALF_WIDTH - 1) as f64 / spr as f64 * z + r as f64 + m as f64 / m_per_rev as f64
}

#[test]
fn gear_shaft_tsa_keeps_the_gear_locked_waveform_and_averages_pinion_tones_to_their_dirichlet_mean()
-> Result<()> {
    let (spr, revs) = (128, 480);
    let ratio = f64::from(TEETH.gear) / f64::from(TEETH.pinion);
    // Gear orders 1, 43 (mesh), 86 and 250 (= pinion order 52.3, 0.41 cycles per pinion sample:
    // the top of the interpolator's flat band); pinion orders 1 and 2 (gear orders 4.78, 9.56).
    let gear_part = |g: f64| {
        0.5 * (2.0 * PI * g + 0.3).sin()
            + (2.0 * PI * 43.0 * g + 0.7).sin()
            + 0.3 * (2.0 * PI * 86.0 * g).cos()
            + 0.1 * (2.0 * PI * 250.0 * g + 1.1).sin()
    };
    let pinion_part = |p: f64| (2.0 * PI * p + 0.2).sin() + 0.5 * (2.0 * PI * 2.0 * p).sin();
    let angle = angle_of(spr, revs, |p| gear_part(p / ratio) + pinion_part(p));
    let t = tsa_gear_shaft(&angle, TEETH)?;
    let m = gear_shaft_samples_per_rev(spr, TEETH);
    assert_eq!((t.samples_per_rev, m), (640, 640));
    assert_eq!(
        t.revs_averaged,
        gear_shaft_revs(angle.data.len(), spr, TEETH)
    );
    let r = t.revs_averaged;
    assert_eq!(r, 100); // (480·128 − 47) / (128·43/9) = 100.4
    // Oracle: the gear part sampled on the gear grid, plus the mean of the pinion part over the
    // averaged gear revolutions, summed directly (the Dirichlet mean of each pinion tone).
    let mut worst = 0.0_f64;
    let (mut pin_sq, mut res_sq) = (0.0, 0.0);
    for (j, &v) in t.signal.iter().enumerate() {
        let g = gear_angle(spr, m, 0, j);
        let pin_mean = (0..r)
            .map(|k| pinion_part(gear_angle(spr, m, k, j) * ratio))
            .sum::<f64>()
            / r as f64;
        worst = worst.max((v - gear_part(g) - pin_mean).abs());
        res_sq += (v - gear_part(g)).powi(2);
        pin_sq += pinion_part(g * ratio).powi(2);
    }
    // Kernel error ≤ 2e-5 per unit amplitude up to 0.42 cycles/sample (module docs), total
    // amplitude 3.4 → ≤ 7e-5.
    assert!(worst < 1e-4, "largest error {worst}");
    // The pinion tones are suppressed at least as 1/√R (here ≈ 1.6/R: whole cycles of 9 gear revs
    // cancel exactly, only the incomplete cycle remains).
    let suppression = (res_sq / pin_sq).sqrt();
    assert!(
        suppression < 1.0 / (r as f64).sqrt() && suppression < 2.0 / r as f64,
        "pinion tones at {suppression} of their level, R = {r}"
    );
    Ok(())
}

#[test]
fn gear_shaft_tsa_reduces_unlocked_noise_by_sqrt_gear_revs() -> Result<()> {
    let (spr, revs) = (128, 960);
    let mut rng = Rng(2024);
    let angle = angle_of(spr, revs, |_| rng.normal());
    let t = tsa_gear_shaft(&angle, TEETH)?;
    let r = t.revs_averaged;
    assert_eq!(r, 200);
    // White noise of variance 1 interpolated by a sinc keeps variance ≈ 1 (Σ sinc²(k − μ) = 1);
    // averaging R independent revolutions divides it by R. 1024 correlated samples: ±15 %.
    let rms = (t.signal.iter().map(|v| v * v).sum::<f64>() / t.signal.len() as f64).sqrt();
    assert_relative_eq!(rms * (r as f64).sqrt(), 1.0, max_relative = 0.15);
    Ok(())
}

/// Gear mesh tone (pinion order 9 = gear order 43), Gaussian noise, and optionally a gear tooth
/// spot: a Gaussian bump of `SPOT_WIDTH` pinion samples once per gear revolution at gear angle ½.
fn spot_angle(spr: usize, revs: usize, spot: f64, seed: u64) -> AngleSignal {
    let ratio = f64::from(TEETH.gear) / f64::from(TEETH.pinion);
    let mut rng = Rng(seed);
    angle_of(spr, revs, |p| {
        let g = p / ratio;
        let dist_samples = (g - g.floor() - 0.5) * ratio * spr as f64;
        (2.0 * PI * 9.0 * p).sin()
            + SPOT_NOISE * rng.normal()
            + spot * (-0.5 * (dist_samples / SPOT_WIDTH).powi(2)).exp()
    })
}

const SPOT_WIDTH: f64 = 2.0;
const SPOT_NOISE: f64 = 0.3;

#[test]
fn gear_tooth_spot_raises_gear_shaft_fm4_to_its_mixture_value_and_leaves_pinion_fm4_unchanged()
-> Result<()> {
    // 430 pinion revs = 90 gear revs exactly: each of the 9 pinion positions a gear spot can take
    // (gear rev r lands at pinion angle r·43/9 mod 1 = r·7/9 mod 1) gets 10 spots. In the pinion
    // TSA the spot is therefore 9 equal bumps of amplitude 1/43 one pinion tooth apart: pure
    // mesh harmonics (orders 9h), which the regular signal removes, so the pinion difference
    // signal and its FM4 are the same with and without the spot.
    let (spr, revs) = (128, 430);
    let opts = GearMetricsOptions::default();
    let clean = spot_angle(spr, revs, 0.0, 77);
    let spotted = spot_angle(spr, revs, 1.0, 77);
    let pinion_fm4 = |a: &AngleSignal| -> Result<f64> {
        Ok(gear_metrics(&tsa_from_angle(a)?, TEETH.pinion, &opts)?
            .fm4
            .unwrap_or(f64::NAN))
    };
    let (p_clean, p_spot) = (pinion_fm4(&clean)?, pinion_fm4(&spotted)?);
    // FM4 of 128 Gaussian samples spreads by √(24/128) = 0.43.
    assert!(
        (p_clean - 3.0).abs() < 1.5,
        "pinion FM4 without spot {p_clean}"
    );
    assert!(
        (p_spot - p_clean).abs() < 1e-3,
        "pinion FM4 {p_spot} with the spot, {p_clean} without"
    );
    // Gear shaft: the difference signal is d = b + n, b the spot's own difference signal
    // (deterministic: the same decomposition of the noise-free spot) and n Gaussian noise. The
    // noise keeps its variance through the sinc (Σ sinc²(k − μ) = 1), is divided by R by the
    // average, fills the gear orders below the pinion grid's Nyquist (64 · 43/9 = 305.8) evenly,
    // and loses the 23 of them the decomposition removes (orders 1, 2, 43h and 43h ± 1 for
    // h = 1..7): s² = σ²/R · (1 − 23/305.8). For independent b and n,
    // E[FM4] ≈ (⟨b⁴⟩ + 6⟨b²⟩s² + 3s⁴) / (⟨b²⟩ + s²)².
    let gear_fm4 = |a: &AngleSignal| -> Result<f64> {
        Ok(gear_metrics(&tsa_gear_shaft(a, TEETH)?, TEETH.gear, &opts)?
            .fm4
            .unwrap_or(f64::NAN))
    };
    let (g_clean, g_spot) = (gear_fm4(&clean)?, gear_fm4(&spotted)?);
    // Over 60 noise seeds the gear FM4 without the spot (640 samples) spreads by 0.22.
    assert!(
        (g_clean - 3.0).abs() < 0.8,
        "gear FM4 without spot {g_clean}"
    );
    let spot_only = tsa_gear_shaft(
        &angle_of(spr, revs, |p| {
            let ratio = f64::from(TEETH.gear) / f64::from(TEETH.pinion);
            let g = p / ratio;
            (-0.5 * ((g - g.floor() - 0.5) * ratio * spr as f64 / SPOT_WIDTH).powi(2)).exp()
        }),
        TEETH,
    )?;
    let b = gear_signals(&spot_only, TEETH.gear, &opts)?.difference;
    let n = b.len() as f64;
    let mean = b.iter().sum::<f64>() / n;
    let m2 = b.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let m4 = b.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / n;
    let s2 = SPOT_NOISE * SPOT_NOISE / spot_only.revs_averaged as f64 * (1.0 - 23.0 / 305.8);
    let want = (m4 + 6.0 * m2 * s2 + 3.0 * s2 * s2) / (m2 + s2).powi(2);
    assert!(want > 20.0, "expected gear FM4 {want}");
    // The cross terms (4⟨b³n⟩, the spread of 6⟨b²n²⟩) sit on the few samples of the bump: over
    // 60 noise seeds FM4 / expectation − 1 had mean 0.008 and standard deviation 0.034, so 12 %
    // is 3.5 σ (and the difference signal's noise variance over s² had mean 0.97).
    assert_relative_eq!(g_spot, want, max_relative = 0.12);
    // The noise-free spot itself comes through the gear TSA as the bump on the gear grid.
    let ratio = f64::from(TEETH.gear) / f64::from(TEETH.pinion);
    let worst = spot_only
        .signal
        .iter()
        .enumerate()
        .map(|(j, v)| {
            let g = gear_angle(spr, spot_only.samples_per_rev, 0, j);
            let bump =
                (-0.5 * ((g - g.floor() - 0.5) * ratio * spr as f64 / SPOT_WIDTH).powi(2)).exp();
            (v - bump).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "spot waveform error {worst}");
    Ok(())
}

#[test]
fn under_2_gear_revs_is_too_few_revolutions_and_2_are_enough() -> Result<()> {
    let spr = 128;
    // 9 pinion revs hold 1.88 gear revs (1.80 after the kernel margin); 11 hold 2.3.
    let short = angle_of(spr, 9, |p| (2.0 * PI * 9.0 * p).sin());
    match tsa_gear_shaft(&short, TEETH) {
        Err(Error::Dsp(DspError::TooFewRevolutions { needed: 2, got: 1 })) => {}
        other => panic!("expected TooFewRevolutions {{ needed: 2, got: 1 }}, got {other:?}"),
    }
    let enough = angle_of(spr, 11, |p| (2.0 * PI * 9.0 * p).sin());
    assert_eq!(tsa_gear_shaft(&enough, TEETH)?.revs_averaged, 2);
    assert!(matches!(
        tsa_gear_shaft(&enough, GearTeeth { pinion: 9, gear: 0 }),
        Err(Error::InvalidArgument { .. })
    ));
    Ok(())
}

#[test]
fn gear_shaft_tsa_keeps_the_gear_waveform_on_an_odd_grid_with_another_tooth_ratio() -> Result<()> {
    // 257 samples per pinion rev and 41/10 teeth: 1093 samples per gear rev, 10 930 distinct
    // fractional offsets (too many to tabulate: the weights are computed point by point).
    let teeth = GearTeeth {
        pinion: 10,
        gear: 41,
    };
    let (spr, revs) = (257, 40);
    let ratio = 41.0 / 10.0;
    let gear_part = |g: f64| (2.0 * PI * 41.0 * g).sin() + 0.4 * (2.0 * PI * 3.0 * g + 0.5).cos();
    let t = tsa_gear_shaft(&angle_of(spr, revs, |p| gear_part(p / ratio)), teeth)?;
    assert_eq!(t.samples_per_rev, 1093);
    assert_eq!(t.revs_averaged, 9); // (40·257 − 47) / (257·4.1) = 9.7
    let origin = (SINC_HALF_WIDTH - 1) as f64 / spr as f64 / ratio;
    let worst = t
        .signal
        .iter()
        .enumerate()
        .map(|(j, v)| (v - gear_part(origin + j as f64 / 1093.0)).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "largest error {worst}");
    Ok(())
}
