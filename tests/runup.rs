//! Order tracking through a speed sweep, order cuts and Campbell maps against closed forms: a
//! linear speed ramp has the shaft angle θ(t) = θ0 + n0/60·t + a·t²/2 (revolutions), so its
//! revolution times and any order's signal A·cos(2πk·θ(t) + φ) are known exactly; plus `analyze`
//! end to end on a run-up recording with a tacho.

use std::f64::consts::PI;
use std::path::Path;

use axlediag::dsp::campbell::{CampbellOptions, campbell_map};
use axlediag::dsp::order_cut::{OrderTrack, order_cuts, track_orders};
use axlediag::error::{DspError, Error, Result};
use axlediag::ingest::{Channel, ChannelKind, ChannelSpec, LayoutSource, Recording};
use axlediag::ingest::{WavSampleFormat, write_wav};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use crate::common::{axlediag, text};

/// A linear pinion-speed ramp from `from_rpm` to `to_rpm` over `duration_s`, starting at shaft
/// angle `theta0_revs`.
#[derive(Clone, Copy)]
struct Ramp {
    from_rpm: f64,
    to_rpm: f64,
    duration_s: f64,
    theta0_revs: f64,
}

impl Ramp {
    /// Shaft speed at t = 0, rev/s.
    fn b(&self) -> f64 {
        self.from_rpm / 60.0
    }

    /// Acceleration, rev/s².
    fn a(&self) -> f64 {
        (self.to_rpm - self.from_rpm) / 60.0 / self.duration_s
    }

    /// Shaft angle at `t` s, revolutions.
    fn revs(&self, t: f64) -> f64 {
        self.theta0_revs + self.b() * t + 0.5 * self.a() * t * t
    }

    /// Time at which the shaft reaches angle `revs` (the root of the quadratic).
    fn time_at(&self, revs: f64) -> f64 {
        let (a, b) = (self.a(), self.b());
        let c = revs - self.theta0_revs;
        // Written as 2c / (b + √(b² + 2ac)) to stay exact for small a.
        2.0 * c / (b + (b * b + 2.0 * a * c).sqrt())
    }

    /// Start times of the whole revolutions inside [0, t_last].
    fn rev_times(&self, t_last: f64) -> Vec<f64> {
        let first = self.theta0_revs.ceil() as i64;
        (first..)
            .map(|k| self.time_at(k as f64))
            .take_while(|&t| t <= t_last)
            .collect()
    }

    /// Σ A·cos(2πk·θ(t) + φ) over `orders` (k, A, φ), sampled at `fs` for `n` samples.
    fn signal(&self, fs: f64, n: usize, orders: &[(f64, f64, f64)]) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let th = self.revs(i as f64 / fs);
                orders
                    .iter()
                    .map(|&(k, a, p)| a * (2.0 * PI * k * th + p).cos())
                    .sum()
            })
            .collect()
    }
}

const SWEEP: Ramp = Ramp {
    from_rpm: 1300.0,
    to_rpm: 3900.0,
    duration_s: 4.0,
    theta0_revs: 0.0,
};

/// Normalized amplitude response of a Hann window to a tone `d` bins away (|d| ≥ 2).
fn hann_leakage(d: f64) -> f64 {
    ((PI * d).sin() / (PI * d * (1.0 - d * d))).abs()
}

/// The phase difference a − b wrapped to (−π, π].
pub(crate) fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y <= -PI { y + 2.0 * PI } else { y }
}

fn chirp_track(fs: f64, orders: &[(f64, f64, f64)], tracked: &[f64]) -> Result<OrderTrack> {
    let n = (SWEEP.duration_s * fs) as usize;
    let x = SWEEP.signal(fs, n, orders);
    let revs = SWEEP.rev_times((n - 1) as f64 / fs);
    track_orders(&[&x], fs, &revs, tracked, 16)
}

#[test]
fn chirp_on_orders_9_and_18_reads_its_amplitude_and_phase_in_every_window() -> Result<()> {
    // Order 18 reaches 1170 Hz = 0.14·fs at 3900 rpm, where the angle grid's interpolation alone
    // would lose 0.13 %: the tracker divides that loss out.
    let orders = [(9.0, 1.0, 0.3), (18.0, 0.5, -1.1)];
    let track = chirp_track(8192.0, &orders, &[9.0, 18.0])?;
    // 173 revolutions in 4 s, a window every 8.
    assert_eq!(track.windows.len(), 20);
    // The ramp is steep: the speed changes inside each window.
    assert!(track.windows.iter().all(|w| w.speed_change > 0.01));
    let mut worst = (0.0_f64, 0.0_f64);
    for (o, &(_, a, p)) in orders.iter().enumerate() {
        for (w, v) in track.windows.iter().zip(&track.values[0][o]) {
            let v = v.expect("both orders are below 0.45·fs");
            let rel = (v.norm() - a).abs() / a;
            let dphi = wrap(v.arg() - p).abs();
            worst = (worst.0.max(rel), worst.1.max(dphi));
            assert!(
                rel < 1e-3,
                "order {o} at {:.0} rpm: |X| = {}",
                w.speed_rpm,
                v.norm()
            );
            assert!(
                dphi < 1e-3,
                "order {o} at {:.0} rpm: arg X = {}",
                w.speed_rpm,
                v.arg()
            );
        }
    }
    println!(
        "worst relative amplitude error {:.2e}, phase error {:.2e} rad",
        worst.0, worst.1
    );
    Ok(())
}

#[test]
fn track_windows_are_whole_revolutions_with_their_mean_speed() -> Result<()> {
    let track = chirp_track(8192.0, &[(9.0, 1.0, 0.0)], &[9.0])?;
    for w in &track.windows {
        let revs = SWEEP.revs(w.end_s) - SWEEP.revs(w.start_s);
        assert!((revs - 16.0).abs() < 1e-9, "{revs} revolutions");
        let mean = 60.0 * 16.0 / (w.end_s - w.start_s);
        assert!((w.speed_rpm - mean).abs() < 1e-9);
        // Closed form of the per-revolution spread on a ramp: the speeds of the first and last
        // revolutions differ by a·Δt over the window (less one revolution's worth).
        assert!(
            w.speed_change > 0.0
                && w.speed_change < 60.0 * SWEEP.a() * (w.end_s - w.start_s) / w.speed_rpm
        );
    }
    // Half-window hop: consecutive windows start 8 revolutions apart.
    for p in track.windows.windows(2) {
        let d = SWEEP.revs(p[1].start_s) - SWEEP.revs(p[0].start_s);
        assert!((d - 8.0).abs() < 1e-9);
    }
    Ok(())
}

#[test]
fn gear_order_9_over_43_leaks_no_more_than_the_hann_kernel_allows() -> Result<()> {
    // Gear order, pinion order 1 of the same amplitude and the mesh order: over 16 revolutions
    // the gear order sits 6.70 bins from its negative-frequency image and 12.65 / 19.35 bins from
    // pinion order 1 and its image; the mesh order 140 bins away adds nothing measurable.
    let kg = 9.0 / 43.0;
    let orders = [(kg, 1.0, 0.7), (1.0, 1.0, -0.4), (9.0, 1.0, 0.0)];
    let track = chirp_track(8192.0, &orders, &[kg, 1.0, 10.0])?;
    // Plus 1e-5 for the interpolation's scatter (order 10 below reads 1.4e-7 of order 9's).
    let bound = hann_leakage(2.0 * kg * 16.0)
        + hann_leakage((1.0 - kg) * 16.0)
        + hann_leakage((1.0 + kg) * 16.0)
        + 1e-5;
    let truth = rustfft::num_complex::Complex64::from_polar(1.0, 0.7);
    let mut worst = 0.0_f64;
    for v in &track.values[0][0] {
        let err = (v.expect("below band") - truth).norm();
        worst = worst.max(err);
        assert!(err <= bound, "gear order error {err} > Hann bound {bound}");
    }
    // Integer orders fall on bins: pinion order 1 does not see the gear order beyond the same
    // kernel, and order 10, absent, stays below the interpolation's scatter of order 9.
    for v in &track.values[0][1] {
        let err = (v.expect("below band") - rustfft::num_complex::Complex64::from_polar(1.0, -0.4))
            .norm();
        assert!(err <= bound, "pinion order error {err}");
    }
    let absent = track.values[0][2]
        .iter()
        .map(|v| v.expect("below band").norm())
        .fold(0.0, f64::max);
    assert!(absent < 1e-4, "order 10 reads {absent}");
    println!(
        "gear order worst error {worst:.2e} (bound {bound:.2e}); order 10 at most {absent:.2e}"
    );
    Ok(())
}

#[test]
fn orders_above_045_fs_at_the_window_top_speed_are_none() -> Result<()> {
    // At 2 kHz, order 18 leaves the band (900 Hz) at 3000 rpm.
    let fs = 2000.0;
    let track = chirp_track(fs, &[(18.0, 1.0, 0.0)], &[9.0, 18.0])?;
    let limit_rpm = 0.45 * fs / 18.0 * 60.0;
    let (mut below, mut above) = (0, 0);
    for (w, (v9, v18)) in track
        .windows
        .iter()
        .zip(track.values[0][0].iter().zip(&track.values[0][1]))
    {
        assert!(v9.is_some(), "order 9 stays below 900 Hz");
        let top_rpm = 60.0 * (SWEEP.a() * w.end_s + SWEEP.b());
        if top_rpm < limit_rpm - 5.0 {
            assert!(v18.is_some(), "top {top_rpm:.0} rpm");
            below += 1;
        } else if top_rpm > limit_rpm + 5.0 {
            assert!(v18.is_none(), "top {top_rpm:.0} rpm");
            above += 1;
        }
    }
    assert!(below > 5 && above > 5, "{below} below, {above} above");
    Ok(())
}

#[test]
fn bad_tracking_parameters_are_errors_naming_them() {
    let x = vec![0.0; 4096];
    let revs: Vec<f64> = (0..10).map(|k| 0.05 * k as f64).collect();
    assert!(matches!(
        track_orders(&[&x], 4096.0, &revs, &[9.0], 1),
        Err(Error::InvalidArgument { ref name, .. }) if name == "window_revs"
    ));
    assert!(matches!(
        track_orders(&[&x], 4096.0, &revs, &[-1.0], 4),
        Err(Error::InvalidArgument { ref name, .. }) if name == "orders"
    ));
    assert!(matches!(
        track_orders(&[&x], 4096.0, &revs, &[9.0], 16),
        Err(Error::Dsp(DspError::TooFewRevolutions {
            needed: 16,
            got: 9
        }))
    ));
}

#[test]
fn order_cuts_average_the_windows_of_each_rpm_bin_coherently() -> Result<()> {
    let orders = [(9.0, 1.0, 0.3), (18.0, 0.5, -1.1)];
    let track = chirp_track(8192.0, &orders, &[9.0, 18.0])?;
    let cuts = order_cuts(&track, &["acc".to_string()], 100.0);
    assert_eq!(cuts.len(), 2);
    for (cut, &(k, a, p)) in cuts.iter().zip(&orders) {
        assert_eq!(cut.channel, "acc");
        assert_eq!(cut.order, k);
        assert_eq!(cut.windows.iter().sum::<usize>(), track.windows.len());
        assert!(cut.rpm_centres.windows(2).all(|w| w[1] > w[0]));
        for (((&c, &amp), &ph), &n) in cut
            .rpm_centres
            .iter()
            .zip(&cut.amplitude)
            .zip(&cut.phase_rad)
            .zip(&cut.windows)
        {
            assert!(((c - 50.0) / 100.0).fract().abs() < 1e-12, "centre {c}");
            assert!(n >= 1);
            assert!((amp - a).abs() / a < 1e-3, "order {k} at {c} rpm: {amp}");
            assert!(wrap(ph - p).abs() < 1e-3);
        }
    }
    // Names default to the channel index; a width that is not > 0 gives nothing.
    assert_eq!(order_cuts(&track, &[], 100.0)[0].channel, "channel_0");
    assert!(order_cuts(&track, &[], 0.0).is_empty());
    Ok(())
}

#[test]
fn campbell_energy_of_a_chirp_lies_on_its_order_line() -> Result<()> {
    let fs = 8192.0;
    let n = (SWEEP.duration_s * fs) as usize;
    let k = 9.0;
    let x = SWEEP.signal(fs, n, &[(k, 1.0, 0.0)]);
    let revs = SWEEP.rev_times((n - 1) as f64 / fs);
    let opts = CampbellOptions::for_rate(fs);
    assert_eq!(opts.frame_len, 2048, "0.25 s at 8192 Hz");
    let map = campbell_map(&x, fs, &revs, &opts)?;
    let df = fs / opts.frame_len as f64;
    assert_eq!(map.freq_hz.len(), opts.frame_len / 2 + 1);
    // 31 frames half a frame apart, in 50 rpm bins over 2600 rpm (a frame spans 162 rpm).
    assert!(
        map.rpm_centres.len() >= 25,
        "{} bins",
        map.rpm_centres.len()
    );
    // Half-width of the line in one bin: Hann main lobe (2 bins), the rpm bin (±25 rpm) and the
    // sweep within a frame (650 rpm/s × 0.25 s), all at order 9.
    let sweep_hz = k * 650.0 * 0.25 / 60.0;
    let half_hz = 2.0 * df + k * 25.0 / 60.0 + sweep_hz;
    for (rpm, amp) in map.rpm_centres.iter().zip(&map.amplitude) {
        let line_hz = k * rpm / 60.0;
        let total: f64 = amp.iter().map(|a| a * a).sum();
        let on: f64 = map
            .freq_hz
            .iter()
            .zip(amp)
            .filter(|(f, _)| (**f - line_hz).abs() <= half_hz)
            .map(|(_, a)| a * a)
            .sum();
        assert!(
            on / total > 0.999,
            "{rpm} rpm: {:.4} of the energy on the line",
            on / total
        );
        let (peak_hz, peak) = map
            .freq_hz
            .iter()
            .zip(amp)
            .fold((0.0, 0.0), |b, (f, a)| if *a > b.1 { (*f, *a) } else { b });
        assert!(
            (peak_hz - line_hz).abs() <= half_hz,
            "{rpm} rpm: peak at {peak_hz} Hz"
        );
        // A swept tone of amplitude 1 read through Hann: at most 1, at least the worst scalloping.
        assert!(peak > 0.5 && peak < 1.0 + 1e-9, "{rpm} rpm: peak {peak}");
    }
    Ok(())
}

// ------------------------------------------------------------------ analyze end to end

/// A tacho of 5 V pulses, high for 30 % of a revolution, whose rising edge is a linear ramp over
/// two samples centred on the revolution start: the Schmitt trigger's mid-level interpolation
/// then recovers the revolution times exactly (a one-sample step would jitter by up to 0.09
/// sample).
fn tacho(ramp: &Ramp, fs: f64, n: usize) -> Vec<f64> {
    let h = 1.0 / fs;
    (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            let th = ramp.revs(t);
            let edge = ramp.time_at(th.round());
            if (t - edge).abs() < h {
                5.0 * (0.5 + 0.5 * (t - edge) / h)
            } else if th - th.floor() < 0.3 {
                5.0
            } else {
                0.0
            }
        })
        .collect()
}

/// A 20 s run-up 1300 → 3900 rpm at 4 kHz: tacho and one accelerometer with orders 9, 18 and the
/// gear order 9/43 (phases referenced to the shaft angle θ = 1, the first tacho edge) plus noise.
pub(crate) fn runup_recording(orders: &[(f64, f64, f64)], noise_rms: f64) -> Recording {
    let fs = 4000.0;
    let ramp = Ramp {
        from_rpm: 1300.0,
        to_rpm: 3900.0,
        duration_s: 20.0,
        theta0_revs: 0.5,
    };
    let n = (ramp.duration_s * fs) as usize;
    // Phases given at θ = 1: shift them to the signal's θ origin.
    let shifted: Vec<(f64, f64, f64)> = orders
        .iter()
        .map(|&(k, a, p)| (k, a, p - 2.0 * PI * k))
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, noise_rms).expect("normal");
    let acc: Vec<f64> = ramp
        .signal(fs, n, &shifted)
        .into_iter()
        .map(|v| v + noise.sample(&mut rng))
        .collect();
    let mut tacho_spec = ChannelSpec::new("tacho", ChannelKind::Tacho, "V");
    tacho_spec.pulses_per_rev = Some(1);
    Recording {
        source: Default::default(),
        sample_rate_hz: fs,
        start_time: None,
        axle_serial: None,
        layout: LayoutSource::HeaderNames,
        channels: vec![
            Channel {
                spec: ChannelSpec::new("acc_pinion", ChannelKind::Acceleration, "m/s^2"),
                samples: acc,
            },
            Channel {
                spec: tacho_spec,
                samples: tacho(&ramp, fs, n),
            },
        ],
    }
}

/// A row of order_cuts.csv: (channel, order, order_name, rpm_centre, amplitude, phase_rad, windows).
pub(crate) type CutRow = (String, f64, String, f64, f64, f64, usize);

/// order_cuts.csv rows.
pub(crate) fn read_cuts(path: &Path) -> Vec<CutRow> {
    let text = std::fs::read_to_string(path).expect("order_cuts.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("channel,order,order_name,rpm_centre,amplitude,phase_rad,windows")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].to_string(),
                f[1].parse().expect("order"),
                f[2].to_string(),
                f[3].parse().expect("rpm"),
                f[4].parse().expect("amplitude"),
                f[5].parse().expect("phase"),
                f[6].parse().expect("windows"),
            )
        })
        .collect()
}

/// Share of the pixels of a PNG that are not white, and whether any is coloured (not grey).
fn ink(path: &Path) -> (f64, bool) {
    let img = std::fs::read(path).expect("png");
    assert_eq!(&img[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let decoder = png_pixels(&img);
    let n = decoder.len().max(1) as f64;
    let inked = decoder
        .iter()
        .filter(|p| p.iter().any(|&c| c < 250))
        .count() as f64;
    let coloured = decoder
        .iter()
        .any(|p| p.iter().max().unwrap_or(&0) - p.iter().min().unwrap_or(&0) > 60);
    (inked / n, coloured)
}

/// RGB pixels of an 8-bit RGB PNG as plotters writes it (zlib via the crate's flate2).
fn png_pixels(img: &[u8]) -> Vec<[u8; 3]> {
    use std::io::Read;
    let mut pos = 8;
    let (mut w, mut bpp, mut idat) = (0usize, 3usize, Vec::new());
    while pos + 8 <= img.len() {
        let len = u32::from_be_bytes([img[pos], img[pos + 1], img[pos + 2], img[pos + 3]]) as usize;
        let kind = &img[pos + 4..pos + 8];
        let body = &img[pos + 8..pos + 8 + len];
        if kind == b"IHDR" {
            w = u32::from_be_bytes([body[0], body[1], body[2], body[3]]) as usize;
            bpp = if body[9] == 6 { 4 } else { 3 };
        } else if kind == b"IDAT" {
            idat.extend_from_slice(body);
        }
        pos += 12 + len;
    }
    let mut raw = Vec::new();
    flate2::read::ZlibDecoder::new(&idat[..])
        .read_to_end(&mut raw)
        .expect("zlib");
    let stride = w * bpp;
    let mut prev = vec![0u8; stride];
    let mut out = Vec::new();
    for row in raw.chunks(stride + 1) {
        let (f, line) = (row[0], &row[1..]);
        let mut cur = vec![0u8; stride];
        for x in 0..stride {
            let a = if x >= bpp { cur[x - bpp] } else { 0 };
            let b = prev[x];
            let c = if x >= bpp { prev[x - bpp] } else { 0 };
            let pred = match f {
                1 => a,
                2 => b,
                3 => ((u16::from(a) + u16::from(b)) / 2) as u8,
                4 => {
                    let p = i16::from(a) + i16::from(b) - i16::from(c);
                    let (pa, pb, pc) = (
                        (p - i16::from(a)).abs(),
                        (p - i16::from(b)).abs(),
                        (p - i16::from(c)).abs(),
                    );
                    if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        b
                    } else {
                        c
                    }
                }
                _ => 0,
            };
            cur[x] = line[x].wrapping_add(pred);
        }
        out.extend(cur.chunks(bpp).map(|p| [p[0], p[1], p[2]]));
        prev = cur;
    }
    out
}

#[test]
fn analyze_of_a_run_up_writes_order_cuts_with_the_known_amplitudes_and_campbell_maps() -> Result<()>
{
    let kg = 9.0 / 43.0;
    let orders = [(9.0, 1.0, 0.3), (18.0, 0.4, -1.1), (kg, 0.3, 0.5)];
    let noise_rms = 0.05;
    let rec = runup_recording(&orders, noise_rms);
    let dir = tempfile::tempdir().map_err(|e| Error::io("tempdir", e))?;
    let wav = dir.path().join("runup.wav");
    write_wav(&wav, &rec, WavSampleFormat::Float32)?;
    rec.channel_map().write_sidecar(&wav)?;
    let out = dir.path().join("out");
    let o = axlediag(
        &[
            "analyze",
            wav.to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
        ],
        dir.path(),
    );
    let stdout = text(&o);
    assert!(o.status.success(), "{stdout}");
    assert!(stdout.contains("run-up"), "{stdout}");
    assert!(stdout.contains("order_cuts.csv"), "{stdout}");
    let rows = read_cuts(&out.join("order_cuts.csv"));
    let names = ["mesh_1x", "mesh_2x", "gear_1x"];
    let mut report = String::new();
    for (&(k, a, p), name) in orders.iter().zip(names) {
        let cut: Vec<_> = rows.iter().filter(|r| r.2 == name).collect();
        assert!(
            cut.iter()
                .all(|r| r.0 == "acc_pinion" && (r.1 - k).abs() < 1e-6)
        );
        let lo = cut.iter().map(|r| r.3).fold(f64::INFINITY, f64::min);
        let hi = cut.iter().map(|r| r.3).fold(0.0, f64::max);
        assert!(lo < 1400.0 && hi > 3800.0, "{name}: bins {lo}..{hi} rpm");
        let (mut worst_a, mut worst_p) = (0.0_f64, 0.0_f64);
        for r in &cut {
            // The noise floor of one window: a Hann DFT of white noise σ over N samples has a
            // complex rms of σ·√(6/N); N = 985 time samples in 16 revolutions at 3900 rpm, the
            // shortest window. Four of those, plus 0.3 % for the interpolation correction.
            let tol = 4.0 * noise_rms * (6.0_f64 / 985.0).sqrt() + 0.003 * a;
            worst_a = worst_a.max((r.4 - a).abs() / a);
            worst_p = worst_p.max(wrap(r.5 - p).abs());
            assert!(
                (r.4 - a).abs() < tol,
                "{name} at {} rpm: {} (expected {a} ± {tol})",
                r.3,
                r.4
            );
            assert!(
                wrap(r.5 - p).abs() < tol / a,
                "{name} at {} rpm: phase {} (expected {p})",
                r.3,
                r.5
            );
            assert!(r.6 >= 1);
        }
        report += &format!(
            "{name}: {} bins, worst amplitude error {:.2} %, phase {:.3} rad; ",
            cut.len(),
            100.0 * worst_a,
            worst_p
        );
    }
    println!("{report}");
    // Mesh 4× (order 36) leaves the band (1800 Hz) at 3000 rpm: no bins above.
    let m4: Vec<f64> = rows
        .iter()
        .filter(|r| r.2 == "mesh_4x")
        .map(|r| r.3)
        .collect();
    assert!(!m4.is_empty() && m4.iter().all(|&c| c < 3000.0), "{m4:?}");
    for stem in ["campbell_acc_pinion", "order_cuts"] {
        for ext in ["png", "svg"] {
            let p = out.join(format!("{stem}.{ext}"));
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 10_000, "{} has {len} bytes", p.display());
        }
        let (share, coloured) = ink(&out.join(format!("{stem}.png")));
        assert!(
            share > 0.05 && coloured,
            "{stem}.png: {share:.3} inked, coloured {coloured}"
        );
    }
    // The block table gives the speed range of each block.
    let blocks = std::fs::read_to_string(out.join("blocks.csv")).expect("blocks.csv");
    assert_eq!(blocks.lines().count(), 3, "20 s in 10 s blocks");
    Ok(())
}

#[test]
fn analyze_at_constant_speed_writes_no_run_up_outputs() -> Result<()> {
    let mut rec = runup_recording(&[(9.0, 1.0, 0.0)], 0.01);
    // 2000 rpm, constant: the ramp's tacho and signal rebuilt at one speed.
    let ramp = Ramp {
        from_rpm: 2000.0,
        to_rpm: 2000.0,
        duration_s: 20.0,
        theta0_revs: 0.5,
    };
    let fs = rec.sample_rate_hz;
    let n = rec.channels[0].samples.len();
    rec.channels[0].samples = ramp.signal(fs, n, &[(9.0, 1.0, 0.0)]);
    rec.channels[1].samples = tacho(&ramp, fs, n);
    let dir = tempfile::tempdir().map_err(|e| Error::io("tempdir", e))?;
    let wav = dir.path().join("steady.wav");
    write_wav(&wav, &rec, WavSampleFormat::Float32)?;
    rec.channel_map().write_sidecar(&wav)?;
    let o = axlediag(&["analyze", "steady.wav", "--out", "out"], dir.path());
    assert!(o.status.success(), "{}", text(&o));
    assert!(!text(&o).contains("run-up"), "{}", text(&o));
    for f in [
        "order_cuts.csv",
        "order_cuts.png",
        "campbell_acc_pinion.png",
    ] {
        assert!(
            !dir.path().join("out").join(f).exists(),
            "{f} written at constant speed"
        );
    }
    assert!(dir.path().join("out/orders.csv").exists());
    Ok(())
}
