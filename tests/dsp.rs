//! Tests of `axlediag::dsp` against peers (numpy / scipy / PyWavelets, values in
//! tests/fixtures/peer_refs.json made by tools/peer_refs.py; versions in its `versions` field:
//! numpy 2.4.6, scipy 1.17.1, PyWavelets 1.8.0) and against closed forms.
//!
//! Peer comparisons use the relative error max|ours − ref| / max|ref| over one array (one node,
//! one spectrum); each test prints its worst value (`cargo test -- --nocapture`).

use axlediag::Error;
use axlediag::error::DspError;
use std::collections::HashMap;
use std::f64::consts::{PI, SQRT_2};
use std::sync::OnceLock;

use approx::assert_relative_eq;
use axlediag::dsp::{
    Band, Detrend, Mode, Order, SpectrumAnalyzer, SpectrumOptions, Stats, Wavelet, WaveletPacket,
    WelchOptions, Window, amplitude_at, amplitude_spectrum, analytic_signal, band_edges_hz,
    bandpass_fft, dwt, dwt_max_level, envelope, envelope_spectrum, frequency_paths, kurtosis,
    natural_paths, peak_near, welch_psd,
};

use proptest::prelude::*;
use serde::Deserialize;

type TestResult = std::result::Result<(), Box<dyn std::error::Error>>;

const FS_HZ: f64 = 4000.0;

// ---------------------------------------------------------------------------------------------
// Fixture

#[derive(Deserialize)]
struct Refs {
    versions: HashMap<String, String>,
    fs_hz: f64,
    signals: HashMap<String, Vec<f64>>,
    sine: SineRef,
    amplitude_spectra: Vec<SpectrumRef>,
    welch: Vec<WelchRef>,
    stats: HashMap<String, StatsRef>,
    hilbert_envelope: HashMap<String, EnvelopeRef>,
    filters: HashMap<String, FilterRef>,
    dwt: Vec<DwtRef>,
    dwt_max_level: Vec<MaxLevelRef>,
    packets: Vec<PacketRef>,
}

#[derive(Deserialize)]
struct SineRef {
    amplitude: f64,
    freq_hz: f64,
    dc: f64,
}

#[derive(Deserialize)]
struct SpectrumRef {
    signal: String,
    window: String,
    detrend: String,
    freq_hz: Vec<f64>,
    amplitude: Vec<f64>,
}

#[derive(Deserialize)]
struct WelchRef {
    signal: String,
    window: String,
    segment_len: usize,
    overlap: usize,
    detrend: String,
    freq_hz: Vec<f64>,
    density: Vec<f64>,
}

#[derive(Deserialize)]
struct StatsRef {
    mean: f64,
    rms: f64,
    peak: f64,
    peak_to_peak: f64,
    crest_factor: f64,
    skewness: f64,
    kurtosis: f64,
}

#[derive(Deserialize)]
struct EnvelopeRef {
    len: usize,
    envelope: Vec<f64>,
}

#[derive(Deserialize)]
struct FilterRef {
    dec_lo: Vec<f64>,
    dec_hi: Vec<f64>,
}

#[derive(Deserialize)]
struct DwtRef {
    len: usize,
    wavelet: String,
    mode: String,
    approx: Vec<f64>,
    detail: Vec<f64>,
}

#[derive(Deserialize)]
struct MaxLevelRef {
    len: usize,
    wavelet: String,
    max_level: usize,
}

#[derive(Deserialize)]
struct PacketRef {
    signal: String,
    wavelet: String,
    mode: String,
    maxlevel: usize,
    levels: Vec<PacketLevelRef>,
}

#[derive(Deserialize)]
struct PacketLevelRef {
    level: usize,
    coefficients: HashMap<String, Vec<f64>>,
    natural: OrderRef,
    freq: OrderRef,
}

#[derive(Deserialize)]
struct OrderRef {
    paths: Vec<String>,
    energies: Vec<f64>,
}

fn refs() -> &'static Refs {
    static REFS: OnceLock<Refs> = OnceLock::new();
    REFS.get_or_init(|| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/peer_refs.json");
        let text = std::fs::read_to_string(path).expect("fixture peer_refs.json is readable");
        serde_json::from_str(&text).expect("fixture peer_refs.json parses")
    })
}

fn signal(name: &str) -> &'static [f64] {
    refs().signals.get(name).expect("fixture signal exists")
}

fn window_named(name: &str) -> Window {
    match name {
        "rectangular" => Window::Rectangular,
        "hann" => Window::Hann,
        "flattop" => Window::FlatTop,
        other => panic!("unknown window {other} in fixture"),
    }
}

fn detrend_named(name: &str) -> Detrend {
    match name {
        "none" => Detrend::None,
        "mean" => Detrend::Mean,
        other => panic!("unknown detrend {other} in fixture"),
    }
}

fn mode_named(name: &str) -> Mode {
    match name {
        "periodization" => Mode::Periodization,
        "symmetric" => Mode::Symmetric,
        other => panic!("unknown mode {other} in fixture"),
    }
}

/// max|a − b| / max|b| (0 when both are all zero); panics on a length mismatch.
fn rel_err(ours: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(ours.len(), reference.len(), "array lengths differ");
    let diff = ours
        .iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let scale = reference.iter().map(|b| b.abs()).fold(0.0, f64::max);
    if scale == 0.0 { diff } else { diff / scale }
}

fn rel(a: f64, b: f64) -> f64 {
    if b == 0.0 {
        a.abs()
    } else {
        ((a - b) / b).abs()
    }
}

/// Seeded standard normal samples: 64-bit LCG (Knuth MMIX constants) + Box–Muller.
fn gaussian(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        // 53 high bits → (0, 1]
        ((state >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    };
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        let (u1, u2) = (uniform(), uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        out.push(r * (2.0 * PI * u2).cos());
        out.push(r * (2.0 * PI * u2).sin());
    }
    out.truncate(n);
    out
}

fn sine(n: usize, amplitude: f64, freq_hz: f64, phase: f64) -> Vec<f64> {
    (0..n)
        .map(|i| amplitude * (2.0 * PI * freq_hz * i as f64 / FS_HZ + phase).sin())
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Fixture sanity

#[test]
fn fixture_names_its_peer_versions() {
    let v = &refs().versions;
    for key in ["numpy", "scipy", "pywt"] {
        assert!(v.contains_key(key), "fixture lacks the {key} version");
    }
    assert_eq!(refs().fs_hz, FS_HZ);
    assert_eq!(signal("noise").len(), 1000);
    assert_eq!(signal("chirp").len(), 1024);
}

// ---------------------------------------------------------------------------------------------
// Wavelets vs PyWavelets

#[test]
fn filters_equal_pywt_dec_lo_and_dec_hi() {
    let mut worst = 0.0_f64;
    for w in Wavelet::ALL {
        let r = &refs().filters[w.name()];
        worst = worst.max(rel_err(w.dec_lo(), &r.dec_lo));
        worst = worst.max(rel_err(&w.dec_hi(), &r.dec_hi));
        assert_eq!(w.dec_lo(), r.dec_lo.as_slice(), "{w} dec_lo");
        assert_eq!(w.dec_hi(), r.dec_hi, "{w} dec_hi");
        assert_eq!(w.dec_len(), 2 * w.order());
    }
    eprintln!("filters vs pywt: worst rel err {worst:e}");
}

#[test]
fn orthonormal_filters_have_unit_norm_and_sum_sqrt_2() {
    for w in Wavelet::ALL {
        let lo = w.dec_lo();
        assert_relative_eq!(lo.iter().sum::<f64>(), SQRT_2, epsilon = 1e-12);
        assert_relative_eq!(lo.iter().map(|c| c * c).sum::<f64>(), 1.0, epsilon = 1e-12);
    }
}

#[test]
fn dwt_matches_pywt_for_short_odd_and_even_lengths() -> TestResult {
    let x = signal("noise");
    let mut worst = 0.0_f64;
    for r in &refs().dwt {
        let w: Wavelet = r.wavelet.parse()?;
        let out = dwt(&x[..r.len], w, mode_named(&r.mode))?;
        assert_eq!(
            out.approx.len(),
            r.approx.len(),
            "{} {} N={}",
            r.wavelet,
            r.mode,
            r.len
        );
        // one scale for both bands: a constant input has a detail band of pure round-off
        let ours = [out.approx.as_slice(), out.detail.as_slice()].concat();
        let reference = [r.approx.as_slice(), r.detail.as_slice()].concat();
        let e = rel_err(&ours, &reference);
        assert!(
            e <= 1e-12,
            "{} {} N={}: rel err {e:e}",
            r.wavelet,
            r.mode,
            r.len
        );
        worst = worst.max(e);
    }
    eprintln!("dwt vs pywt: worst rel err {worst:e}");
    Ok(())
}

#[test]
fn dwt_max_level_matches_pywt() -> TestResult {
    for r in &refs().dwt_max_level {
        let w: Wavelet = r.wavelet.parse()?;
        assert_eq!(
            dwt_max_level(r.len, w.dec_len()),
            r.max_level,
            "N={} {}",
            r.len,
            r.wavelet
        );
    }
    Ok(())
}

#[test]
fn wavelet_packet_coefficients_match_pywt_within_1e_9() -> TestResult {
    let mut worst = 0.0_f64;
    for p in &refs().packets {
        let w: Wavelet = p.wavelet.parse()?;
        let wp = WaveletPacket::new(signal(&p.signal), w, mode_named(&p.mode), 4)?;
        for lvl in &p.levels {
            for node in wp.get_level(lvl.level, Order::Natural)? {
                let reference = &lvl.coefficients[&node.path];
                let e = rel_err(&node.coefficients, reference);
                assert!(
                    e <= 1e-9,
                    "{} {} {} node {}: rel err {e:e}",
                    p.signal,
                    p.wavelet,
                    p.mode,
                    node.path
                );
                worst = worst.max(e);
            }
        }
    }
    eprintln!("wavelet packet coefficients vs pywt: worst rel err {worst:e}");
    Ok(())
}

#[test]
fn wavelet_packet_paths_and_orders_equal_pywt() -> TestResult {
    for p in &refs().packets {
        let w: Wavelet = p.wavelet.parse()?;
        let wp = WaveletPacket::new(signal(&p.signal), w, mode_named(&p.mode), 4)?;
        for lvl in &p.levels {
            for (order, r) in [
                (Order::Natural, &lvl.natural),
                (Order::Frequency, &lvl.freq),
            ] {
                let paths: Vec<String> = wp
                    .get_level(lvl.level, order)?
                    .into_iter()
                    .map(|n| n.path)
                    .collect();
                assert_eq!(
                    paths, r.paths,
                    "{} level {} {order:?}",
                    p.wavelet, lvl.level
                );
            }
            assert_eq!(natural_paths(lvl.level), lvl.natural.paths);
            assert_eq!(frequency_paths(lvl.level), lvl.freq.paths);
        }
    }
    Ok(())
}

#[test]
fn wavelet_packet_energies_match_pywt() -> TestResult {
    let mut worst = 0.0_f64;
    for p in &refs().packets {
        let w: Wavelet = p.wavelet.parse()?;
        let wp = WaveletPacket::new(signal(&p.signal), w, mode_named(&p.mode), 4)?;
        for lvl in &p.levels {
            for (order, r) in [
                (Order::Natural, &lvl.natural),
                (Order::Frequency, &lvl.freq),
            ] {
                let e = rel_err(&wp.energies(lvl.level, order)?, &r.energies);
                assert!(
                    e <= 1e-9,
                    "{} level {} {order:?}: {e:e}",
                    p.wavelet,
                    lvl.level
                );
                worst = worst.max(e);
                let total: f64 = r.energies.iter().sum();
                let fractions: Vec<f64> = r.energies.iter().map(|v| v / total).collect();
                let e = rel_err(&wp.energy_fractions(lvl.level, order)?, &fractions);
                assert!(
                    e <= 1e-9,
                    "fractions {} level {} {order:?}: {e:e}",
                    p.wavelet,
                    lvl.level
                );
            }
        }
    }
    eprintln!("wavelet packet energies vs pywt: worst rel err {worst:e}");
    Ok(())
}

#[test]
fn wavelet_packet_default_depth_equals_pywt_maxlevel() -> TestResult {
    for p in &refs().packets {
        let w: Wavelet = p.wavelet.parse()?;
        let n = signal(&p.signal).len();
        assert_eq!(dwt_max_level(n, w.dec_len()), p.maxlevel);
    }
    Ok(())
}

#[test]
fn packet_energies_sum_to_signal_energy_for_periodization() -> TestResult {
    let x = signal("chirp"); // 1024 = 2^10 samples: no odd-length padding at any level
    let energy: f64 = x.iter().map(|v| v * v).sum();
    let mut worst = 0.0_f64;
    for w in Wavelet::ALL {
        let deepest = dwt_max_level(x.len(), w.dec_len()).min(6);
        let wp = WaveletPacket::new(x, w, Mode::Periodization, deepest)?;
        for level in 1..=deepest {
            let total: f64 = wp.energies(level, Order::Frequency)?.iter().sum();
            let e = rel(total, energy);
            assert!(e <= 1e-12, "{w} level {level}: rel err {e:e}");
            worst = worst.max(e);
        }
    }
    eprintln!("packet energy preservation: worst rel err {worst:e}");
    Ok(())
}

#[test]
fn frequency_order_band_edges_tile_zero_to_nyquist() {
    for level in 1..=6 {
        let edges = band_edges_hz(level, FS_HZ);
        assert_eq!(edges.len(), 1 << level);
        assert_eq!(edges[0].0, 0.0);
        assert_relative_eq!(edges[edges.len() - 1].1, FS_HZ / 2.0);
        for (i, (lo, hi)) in edges.iter().enumerate() {
            let width = FS_HZ / f64::from(1u32 << (level + 1));
            assert_relative_eq!(*lo, i as f64 * width);
            assert_relative_eq!(*hi, (i + 1) as f64 * width);
        }
    }
}

#[test]
fn tone_energy_lands_in_its_frequency_ordered_band() -> TestResult {
    // 1 s of a 1300 Hz tone; level 3 bands are 250 Hz wide, so 1300 Hz is band 5 [1250, 1500).
    let x = sine(4096, 1.0, 1300.0, 0.0);
    let wp = WaveletPacket::new(&x, Wavelet::Db8, Mode::Periodization, 3)?;
    let fractions = wp.energy_fractions(3, Order::Frequency)?;
    let best = fractions
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i);
    assert_eq!(best, Some(5), "fractions {fractions:?}");
    assert!(fractions[5] > 0.8);
    Ok(())
}

#[test]
fn wavelet_packet_levels_1_to_6_decompose() -> TestResult {
    let x = gaussian(4000, 7);
    let wp = WaveletPacket::new(&x, Wavelet::Db4, Mode::Symmetric, 6)?;
    let nodes = wp.get_level(6, Order::Frequency)?;
    assert_eq!(nodes.len(), 64);
    assert!(nodes.iter().all(|n| n.path.len() == 6));
    assert_eq!(wp.get_level(0, Order::Natural)?[0].coefficients, x);
    Ok(())
}

#[test]
fn too_deep_levels_are_level_too_deep_errors() -> TestResult {
    // db4 (8 taps) on 100 samples: pywt.dwt_max_level(100, 8) = floor(log2(100 / 7)) = 3.
    let x = gaussian(100, 3);
    match WaveletPacket::new(&x, Wavelet::Db4, Mode::Periodization, 4) {
        Err(Error::Dsp(DspError::LevelTooDeep {
            level: 4,
            max_level: 3,
            len: 100,
        })) => {}
        other => panic!("expected LevelTooDeep, got {other:?}"),
    }
    let wp = WaveletPacket::new(&x, Wavelet::Db4, Mode::Periodization, 2)?;
    assert!(matches!(
        wp.get_level(3, Order::Natural),
        Err(Error::Dsp(DspError::LevelTooDeep {
            level: 3,
            max_level: 2,
            len: 100
        }))
    ));
    Ok(())
}

#[test]
fn unknown_wavelet_names_are_unsupported_wavelet_errors() {
    assert!(matches!(
        "db11".parse::<Wavelet>(),
        Err(Error::Dsp(DspError::UnsupportedWavelet { .. }))
    ));
    assert!(matches!(
        "sym4".parse::<Wavelet>(),
        Err(Error::Dsp(DspError::UnsupportedWavelet { .. }))
    ));
    assert!(matches!("DB4".parse::<Wavelet>(), Ok(Wavelet::Db4)));
}

#[test]
fn all_zero_signal_has_no_energy_fractions() -> TestResult {
    let wp = WaveletPacket::new(&[0.0; 64], Wavelet::Db2, Mode::Periodization, 2)?;
    assert!(matches!(
        wp.energy_fractions(2, Order::Frequency),
        Err(Error::Dsp(DspError::ZeroTotal { .. }))
    ));
    Ok(())
}

/// `packet_energy_fractions` (or `packet_energies` when `fractions` is false) against the same
/// level of a `WaveletPacket` tree: worst relative error when both succeed, `None` when both fail
/// with the same error; panics when only one fails or the errors differ.
fn packet_vs_tree(
    x: &[f64],
    wavelet: Wavelet,
    mode: Mode,
    level: usize,
    order: Order,
    fractions: bool,
) -> Option<f64> {
    let tree = WaveletPacket::new(x, wavelet, mode, level).and_then(|wp| match fractions {
        true => wp.energy_fractions(level, order),
        false => wp.energies(level, order),
    });
    let fast = match fractions {
        true => axlediag::dsp::packet_energy_fractions(x, wavelet, mode, level, order),
        false => axlediag::dsp::packet_energies(x, wavelet, mode, level, order),
    };
    let case = format!("{wavelet} {mode:?} {order:?} N={} level {level}", x.len());
    match (fast, tree) {
        (Ok(ours), Ok(reference)) => {
            assert_eq!(ours.len(), 1 << level, "{case}");
            Some(rel_err(&ours, &reference))
        }
        (Err(ours), Err(reference)) => {
            assert_eq!(format!("{ours:?}"), format!("{reference:?}"), "{case}");
            None
        }
        (ours, reference) => panic!("{case}: {ours:?} vs {reference:?}"),
    }
}

#[test]
fn packet_energy_fractions_equal_the_wavelet_packet_tree_within_1e_12() {
    // Lengths below every filter (only level 0 exists), odd and even, powers of two and
    // multiples of 2^level (periodization streams those), one long enough for many chunks.
    let lengths = [
        1, 2, 3, 5, 7, 8, 15, 16, 19, 20, 33, 64, 100, 127, 255, 256, 513, 1000, 1001, 4096, 4099,
        24_000,
    ];
    let wavelets = [
        Wavelet::Db1,
        Wavelet::Db2,
        Wavelet::Db4,
        Wavelet::Db8,
        Wavelet::Db10,
    ];
    let (mut worst, mut compared, mut refused) = (0.0_f64, 0, 0);
    for n in lengths {
        let x = gaussian(n, n as u64 + 11);
        for wavelet in wavelets {
            for mode in [Mode::Periodization, Mode::Symmetric] {
                for order in [Order::Natural, Order::Frequency] {
                    for level in 0..=4 {
                        for fractions in [true, false] {
                            match packet_vs_tree(&x, wavelet, mode, level, order, fractions) {
                                Some(e) => {
                                    assert!(
                                        e <= 1e-12,
                                        "{wavelet} {mode:?} {order:?} N={n} level {level}: {e:e}"
                                    );
                                    worst = worst.max(e);
                                    compared += 1;
                                }
                                None => refused += 1,
                            }
                        }
                    }
                }
            }
        }
    }
    eprintln!(
        "packet energies vs tree: {compared} cases, worst rel err {worst:e}; {refused} errors alike"
    );
    assert!(
        compared > 1500 && refused > 300,
        "{compared} compared, {refused} refused"
    );
}

#[test]
fn packet_energy_fractions_of_a_60_s_channel_equal_the_tree_bit_for_bit() -> TestResult {
    // The feature pipeline's call: 60 s at 4 kHz, db4, periodization, level 3, frequency order.
    let x = gaussian(240_000, 2024);
    let tree = WaveletPacket::new(&x, Wavelet::Db4, Mode::Periodization, 3)?
        .energy_fractions(3, Order::Frequency)?;
    let fast = axlediag::dsp::packet_energy_fractions(
        &x,
        Wavelet::Db4,
        Mode::Periodization,
        3,
        Order::Frequency,
    )?;
    assert_eq!(fast, tree);
    Ok(())
}

#[test]
fn packet_energy_fractions_report_the_errors_of_the_wavelet_packet_tree() {
    use axlediag::dsp::packet_energy_fractions as fractions;
    let per = Mode::Periodization;
    assert!(matches!(
        fractions(&[], Wavelet::Db4, per, 1, Order::Frequency),
        Err(Error::TooShort {
            needed: 1,
            got: 0,
            ..
        })
    ));
    assert!(matches!(
        fractions(
            &[1.0, 2.0, f64::NAN, 4.0],
            Wavelet::Db1,
            per,
            1,
            Order::Natural
        ),
        Err(Error::Dsp(DspError::NonFinite { index: 2, .. }))
    ));
    let mut x = gaussian(300, 5);
    x[299] = f64::NEG_INFINITY;
    assert!(matches!(
        fractions(&x, Wavelet::Db2, Mode::Symmetric, 2, Order::Natural),
        Err(Error::Dsp(DspError::NonFinite { index: 299, .. }))
    ));
    // db4 (8 taps) on 100 samples: pywt.dwt_max_level(100, 8) = 3.
    assert!(matches!(
        fractions(&gaussian(100, 3), Wavelet::Db4, per, 4, Order::Frequency),
        Err(Error::Dsp(DspError::LevelTooDeep {
            level: 4,
            max_level: 3,
            len: 100
        }))
    ));
    assert!(matches!(
        fractions(&[0.0; 64], Wavelet::Db2, per, 2, Order::Frequency),
        Err(Error::Dsp(DspError::ZeroTotal { .. }))
    ));
    for level in [0, 2] {
        assert!(
            axlediag::dsp::packet_energies(&[0.0; 64], Wavelet::Db2, per, level, Order::Natural)
                .is_ok_and(|e| e.iter().all(|v| *v == 0.0))
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Spectra vs numpy / scipy

#[test]
fn amplitude_spectrum_matches_numpy_rfft_calibration() -> TestResult {
    let mut worst = 0.0_f64;
    for r in &refs().amplitude_spectra {
        let options = SpectrumOptions {
            window: window_named(&r.window),
            detrend: detrend_named(&r.detrend),
        };
        let s = amplitude_spectrum(signal(&r.signal), FS_HZ, options)?;
        let ef = rel_err(&s.freq_hz, &r.freq_hz);
        assert!(ef <= 1e-14, "freq {} {}: {ef:e}", r.signal, r.window);
        let e = rel_err(&s.amplitude, &r.amplitude);
        assert!(e <= 1e-12, "{} {} {}: {e:e}", r.signal, r.window, r.detrend);
        worst = worst.max(e);
    }
    eprintln!("amplitude spectrum vs numpy: worst rel err {worst:e}");
    Ok(())
}

#[test]
fn welch_matches_scipy_within_1e_9() -> TestResult {
    let mut worst = 0.0_f64;
    for r in &refs().welch {
        let options = WelchOptions {
            segment_len: r.segment_len,
            overlap: r.overlap,
            window: window_named(&r.window),
            detrend: detrend_named(&r.detrend),
        };
        let psd = welch_psd(signal(&r.signal), FS_HZ, options)?;
        assert!(rel_err(&psd.freq_hz, &r.freq_hz) <= 1e-14);
        let e = rel_err(&psd.density, &r.density);
        assert!(
            e <= 1e-9,
            "{} {} {}: {e:e}",
            r.signal,
            r.window,
            r.segment_len
        );
        worst = worst.max(e);
    }
    eprintln!("welch vs scipy: worst rel err {worst:e}");
    Ok(())
}

#[test]
fn stats_match_scipy_skew_and_kurtosis() -> TestResult {
    let mut worst = 0.0_f64;
    for (name, r) in &refs().stats {
        let s = Stats::of(signal(name))?;
        let pairs = [
            (s.mean, r.mean),
            (s.rms, r.rms),
            (s.peak, r.peak),
            (s.peak_to_peak, r.peak_to_peak),
            (s.crest_factor.unwrap_or(f64::NAN), r.crest_factor),
            (s.skewness.unwrap_or(f64::NAN), r.skewness),
            (s.kurtosis.unwrap_or(f64::NAN), r.kurtosis),
        ];
        for (i, (ours, reference)) in pairs.into_iter().enumerate() {
            // mean and skewness may be ~0 (sine skewness is 4e-16): compare those on the signal's
            // scale (mean / rms) or absolutely (skewness), the rest relatively
            let e = match i {
                0 => (ours - reference).abs() / r.rms,
                5 => (ours - reference).abs() / reference.abs().max(1.0),
                _ => rel(ours, reference),
            };
            assert!(
                e <= 1e-12,
                "{name} field {i}: ours {ours} vs {reference} ({e:e})"
            );
            worst = worst.max(e);
        }
    }
    eprintln!("stats vs scipy: worst rel err {worst:e}");
    Ok(())
}

#[test]
fn hilbert_envelope_matches_scipy() -> TestResult {
    let mut worst = 0.0_f64;
    for (name, r) in &refs().hilbert_envelope {
        let source = if name == "noise_odd" {
            "noise"
        } else {
            name.as_str()
        };
        let env = envelope(&signal(source)[..r.len])?;
        let e = rel_err(&env, &r.envelope);
        assert!(e <= 1e-12, "{name}: {e:e}");
        worst = worst.max(e);
    }
    eprintln!("hilbert envelope vs scipy: worst rel err {worst:e}");
    Ok(())
}

#[test]
fn analytic_signal_real_part_is_the_signal() -> TestResult {
    let x = signal("chirp");
    let z = analytic_signal(x)?;
    let re: Vec<f64> = z.iter().map(|c| c.re).collect();
    assert!(rel_err(&re, x) <= 1e-13);
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Closed forms

#[test]
fn kurtosis_of_sine_is_1_5_and_crest_factor_is_sqrt_2() -> TestResult {
    // 50 whole periods of 100 Hz at 4 kHz (40 samples a period), phase chosen off the peaks.
    let x = sine(2000, 3.0, 100.0, 0.1);
    let s = Stats::of(&x)?;
    assert_relative_eq!(s.kurtosis.unwrap_or(f64::NAN), 1.5, epsilon = 1e-12);
    assert_relative_eq!(s.skewness.unwrap_or(f64::NAN), 0.0, epsilon = 1e-12);
    assert_relative_eq!(s.rms, 3.0 / SQRT_2, epsilon = 1e-12);
    // peak of the samples; at 40 samples/period with phase 0.1 rad the true peak is missed by
    // at most 1 − cos(π/40) ≈ 3.1e-3 of A
    let crest = s.crest_factor.unwrap_or(f64::NAN);
    assert!((crest - SQRT_2).abs() <= SQRT_2 * 3.1e-3, "crest {crest}");
    let exact_peak = sine(2000, 3.0, 100.0, 0.0); // samples the crest exactly (i = 10 → π/2)
    let crest = Stats::of(&exact_peak)?.crest_factor.unwrap_or(f64::NAN);
    assert_relative_eq!(crest, SQRT_2, epsilon = 1e-12);
    Ok(())
}

#[test]
fn kurtosis_of_gaussian_is_3_within_0_1() -> TestResult {
    let x = gaussian(100_000, 20_240_601);
    let k = kurtosis(&x)?.unwrap_or(f64::NAN);
    assert!((k - 3.0).abs() <= 0.1, "kurtosis {k}");
    let s = Stats::of(&x)?;
    assert!(s.skewness.unwrap_or(f64::NAN).abs() <= 0.05);
    Ok(())
}

#[test]
fn kurtosis_ignores_a_large_offset() -> TestResult {
    let x = sine(2000, 1.0, 100.0, 0.1);
    let shifted: Vec<f64> = x.iter().map(|v| v + 1e6).collect();
    let k0 = kurtosis(&x)?.unwrap_or(f64::NAN);
    let k1 = kurtosis(&shifted)?.unwrap_or(f64::NAN);
    assert!((k0 - k1).abs() <= 1e-6, "{k0} vs {k1}");
    Ok(())
}

#[test]
fn sine_on_a_bin_peaks_at_its_amplitude_for_each_window() -> TestResult {
    let amplitude = 2.5;
    for n in [1000usize, 1024, 999] {
        let bin = 50usize;
        let f = bin as f64 * FS_HZ / n as f64;
        let x = sine(n, amplitude, f, 0.7);
        for window in [Window::Rectangular, Window::Hann, Window::FlatTop] {
            let options = SpectrumOptions {
                window,
                detrend: Detrend::None,
            };
            let s = amplitude_spectrum(&x, FS_HZ, options)?;
            let (fp, ap) = peak_near(&s, f, 10.0)?;
            assert_relative_eq!(fp, f, epsilon = 1e-9);
            assert_relative_eq!(ap, amplitude, max_relative = 1e-12);
            assert_relative_eq!(amplitude_at(&s, f)?, amplitude, max_relative = 1e-12);
        }
    }
    Ok(())
}

#[test]
fn flat_top_reads_an_off_bin_sine_within_0_01_db() -> TestResult {
    // scipy's 5-term flat-top scallops by at most 0.0098 dB (0.112 %) at half a bin (numpy's
    // rfft gives the same), so 0.1 % holds only up to ~0.48 bin; up to 0.4 bin it is within 0.03 %.
    let n = 1000;
    let amplitude = 1.3;
    let df = FS_HZ / n as f64;
    let mut worst_db = 0.0_f64;
    for offset in [0.1, 0.25, 0.37, 0.45, 0.5] {
        let f = (100.0 + offset) * df;
        let x = sine(n, amplitude, f, 0.2);
        let options = SpectrumOptions {
            window: Window::FlatTop,
            detrend: Detrend::None,
        };
        let (_, a) = peak_near(&amplitude_spectrum(&x, FS_HZ, options)?, f, 2.0 * df)?;
        let err = (a - amplitude).abs() / amplitude;
        let err_db = (20.0 * (a / amplitude).log10()).abs();
        assert!(err_db <= 0.01, "offset {offset} bins: {err_db} dB");
        if offset <= 0.4 {
            assert!(err <= 3e-4, "offset {offset} bins: rel err {err:e}");
        }
        worst_db = worst_db.max(err_db);
        // Hann scallops by up to 1.42 dB (−15 %) at half a bin: flat-top must beat it.
        let hann = SpectrumOptions {
            window: Window::Hann,
            detrend: Detrend::None,
        };
        let (_, ah) = peak_near(&amplitude_spectrum(&x, FS_HZ, hann)?, f, 2.0 * df)?;
        assert!((ah - amplitude).abs() >= (a - amplitude).abs());
    }
    eprintln!("flat-top off-bin worst scalloping: {worst_db:.4} dB");
    Ok(())
}

#[test]
fn rectangular_spectrum_obeys_parseval() -> TestResult {
    for name in ["noise", "chirp", "sine"] {
        let x = signal(name);
        let options = SpectrumOptions {
            window: Window::Rectangular,
            detrend: Detrend::None,
        };
        let s = amplitude_spectrum(x, FS_HZ, options)?;
        let ms = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
        assert_relative_eq!(s.mean_square(), ms, max_relative = 1e-12);
    }
    let odd = &signal("noise")[..999];
    let s = amplitude_spectrum(
        odd,
        FS_HZ,
        SpectrumOptions {
            window: Window::Rectangular,
            detrend: Detrend::None,
        },
    )?;
    let ms = odd.iter().map(|v| v * v).sum::<f64>() / odd.len() as f64;
    assert_relative_eq!(s.mean_square(), ms, max_relative = 1e-12);
    Ok(())
}

#[test]
fn welch_integral_equals_variance() -> TestResult {
    let sigma = 0.7;
    let x: Vec<f64> = gaussian(100_000, 99)
        .into_iter()
        .map(|v| 0.3 + sigma * v)
        .collect();
    let psd = welch_psd(&x, FS_HZ, WelchOptions::default())?;
    let var = Stats::of(&x).map(|s| s.rms * s.rms - s.mean * s.mean)?;
    let integral = psd.mean_square();
    assert!(
        rel(integral, var) <= 0.02,
        "∫PSD df = {integral}, variance = {var}"
    );
    // a tone: ∫PSD df = A²/2
    let tone = sine(8000, 2.0, 437.0, 0.0);
    let psd = welch_psd(&tone, FS_HZ, WelchOptions::default())?;
    assert!(
        rel(psd.mean_square(), 2.0) <= 0.01,
        "tone ∫PSD df {}",
        psd.mean_square()
    );
    Ok(())
}

#[test]
fn window_gains_match_closed_forms() {
    let n = 1000;
    assert_relative_eq!(Window::Rectangular.coherent_gain(n), 1.0);
    assert_relative_eq!(Window::Hann.coherent_gain(n), 0.5, epsilon = 1e-12);
    assert_relative_eq!(Window::Hann.noise_gain(n), 0.375, epsilon = 1e-12);
    assert_relative_eq!(Window::Hann.enbw_bins(n), 1.5, epsilon = 1e-12);
    assert_relative_eq!(
        Window::FlatTop.coherent_gain(n),
        0.21557895,
        epsilon = 1e-12
    );
    // HFT/SRS flat-top ENBW ≈ 3.77 bins (Σ a_k² / 2 + a0² / 2) / a0²
    let a = [
        0.21557895,
        0.41663158,
        0.277263158,
        0.083578947,
        0.006947368,
    ];
    let enbw = (a[0] * a[0] + a[1..].iter().map(|v| v * v / 2.0).sum::<f64>()) / (a[0] * a[0]);
    assert_relative_eq!(Window::FlatTop.enbw_bins(n), enbw, epsilon = 1e-12);
    let w = Window::Hann.coefficients(8);
    assert_eq!(w[0], 0.0); // periodic: starts at zero, does not end at zero
    assert_relative_eq!(w[4], 1.0);
    assert!(w[7] > 0.1);
    assert_eq!(Window::Hann.coefficients(1), vec![1.0]);
}

#[test]
fn spectrum_analyzer_reuse_equals_the_free_function() -> TestResult {
    let x = signal("noise");
    let options = SpectrumOptions::default();
    let mut analyzer = SpectrumAnalyzer::new(250, FS_HZ, options)?;
    let mut buf = vec![0.0; 126];
    for block in x.chunks_exact(250) {
        analyzer.process_into(block, &mut buf)?;
        let once = amplitude_spectrum(block, FS_HZ, options)?;
        assert_eq!(buf, once.amplitude);
    }
    assert!(matches!(
        analyzer.process(&x[..10]),
        Err(Error::InvalidArgument { .. })
    ));
    Ok(())
}

#[test]
fn peak_near_finds_the_largest_bin_and_reports_empty_ranges() -> TestResult {
    let r = &refs().sine;
    let x = signal("sine");
    let s = amplitude_spectrum(x, FS_HZ, SpectrumOptions::default())?;
    let (f, a) = peak_near(&s, r.freq_hz + 7.0, 10.0)?;
    assert_eq!(f, r.freq_hz);
    assert_relative_eq!(a, r.amplitude, max_relative = 1e-12);
    // Detrend::Mean removed the DC offset; Detrend::None keeps it at DC.
    assert!(amplitude_at(&s, 0.0)? < 1e-12);
    let raw = amplitude_spectrum(
        x,
        FS_HZ,
        SpectrumOptions {
            window: Window::Rectangular,
            detrend: Detrend::None,
        },
    )?;
    assert_relative_eq!(amplitude_at(&raw, 0.0)?, r.dc, max_relative = 1e-9);
    assert!(matches!(
        peak_near(&s, 2500.0, 10.0),
        Err(Error::Dsp(DspError::NoBinInRange { .. }))
    ));
    assert!(matches!(
        amplitude_at(&s, -30.0),
        Err(Error::Dsp(DspError::NoBinInRange { .. }))
    ));
    assert!(matches!(
        peak_near(&s, 100.0, -1.0),
        Err(Error::InvalidArgument { .. })
    ));
    Ok(())
}

#[test]
fn bandpass_keeps_an_in_band_tone_and_removes_the_rest() -> TestResult {
    let n = 4000;
    let keep = sine(n, 1.0, 800.0, 0.3);
    let drop = sine(n, 0.5, 200.0, 1.1);
    let x: Vec<f64> = keep.iter().zip(&drop).map(|(a, b)| a + b + 0.25).collect();
    let y = bandpass_fft(
        &x,
        FS_HZ,
        Band {
            low_hz: 500.0,
            high_hz: 1500.0,
        },
    )?;
    assert!(rel_err(&y, &keep) <= 1e-12);
    assert!(matches!(
        bandpass_fft(
            &x,
            FS_HZ,
            Band {
                low_hz: 500.0,
                high_hz: 2500.0
            }
        ),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        bandpass_fft(
            &x,
            FS_HZ,
            Band {
                low_hz: 900.0,
                high_hz: 800.0
            }
        ),
        Err(Error::InvalidArgument { .. })
    ));
    Ok(())
}

#[test]
fn envelope_spectrum_shows_the_modulation_line() -> TestResult {
    // carrier 1000 Hz, amplitude 2, modulated at 50 Hz with depth 0.3: envelope 2(1 + 0.3 cos),
    // so the envelope spectrum reads 0.6 at 50 Hz.
    let n = 4000;
    let x: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / FS_HZ;
            2.0 * (1.0 + 0.3 * (2.0 * PI * 50.0 * t).cos()) * (2.0 * PI * 1000.0 * t).sin()
        })
        .collect();
    let band = Band {
        low_hz: 800.0,
        high_hz: 1200.0,
    };
    let s = envelope_spectrum(&x, FS_HZ, band, SpectrumOptions::default())?;
    let (f, a) = peak_near(&s, 50.0, 5.0)?;
    assert_eq!(f, 50.0);
    assert_relative_eq!(a, 0.6, max_relative = 1e-9);
    let env = envelope(&x)?;
    let expected: Vec<f64> = (0..n)
        .map(|i| 2.0 * (1.0 + 0.3 * (2.0 * PI * 50.0 * i as f64 / FS_HZ).cos()))
        .collect();
    assert!(rel_err(&env, &expected) <= 1e-9);
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Degenerate input

#[test]
fn zero_variance_signals_have_no_skewness_or_kurtosis() -> TestResult {
    let constant = Stats::of(&[0.1; 10])?; // 0.1 × 10 does not sum exactly: round-off must not fake a variance
    assert_eq!(constant.skewness, None);
    assert_eq!(constant.kurtosis, None);
    assert_relative_eq!(
        constant.crest_factor.unwrap_or(f64::NAN),
        1.0,
        epsilon = 1e-12
    );
    assert_eq!(constant.peak_to_peak, 0.0);
    let zeros = Stats::of(&[0.0; 16])?;
    assert_eq!(zeros.crest_factor, None);
    assert_eq!(zeros.kurtosis, None);
    assert_eq!(zeros.rms, 0.0);
    assert_eq!(Stats::of(&[4.2])?.kurtosis, None);
    Ok(())
}

#[test]
fn empty_input_is_too_short_everywhere() {
    let e: &[f64] = &[];
    assert!(matches!(
        Stats::of(e),
        Err(Error::TooShort {
            needed: 1,
            got: 0,
            ..
        })
    ));
    assert!(matches!(
        amplitude_spectrum(e, FS_HZ, SpectrumOptions::default()),
        Err(Error::TooShort {
            needed: 1,
            got: 0,
            ..
        })
    ));
    assert!(matches!(
        welch_psd(e, FS_HZ, WelchOptions::default()),
        Err(Error::TooShort {
            needed: 256,
            got: 0,
            ..
        })
    ));
    assert!(matches!(envelope(e), Err(Error::TooShort { .. })));
    assert!(matches!(
        dwt(e, Wavelet::Db4, Mode::Symmetric),
        Err(Error::TooShort { .. })
    ));
    assert!(matches!(
        WaveletPacket::new(e, Wavelet::Db4, Mode::Periodization, 1),
        Err(Error::TooShort { .. })
    ));
}

#[test]
fn non_finite_samples_are_reported_with_their_index() {
    let x = [1.0, 2.0, f64::NAN, 4.0];
    assert!(matches!(
        Stats::of(&x),
        Err(Error::Dsp(DspError::NonFinite { index: 2, .. }))
    ));
    let y = [0.0, f64::INFINITY];
    assert!(matches!(
        amplitude_spectrum(&y, FS_HZ, SpectrumOptions::default()),
        Err(Error::Dsp(DspError::NonFinite { index: 1, .. }))
    ));
    assert!(matches!(
        envelope(&y),
        Err(Error::Dsp(DspError::NonFinite { index: 1, .. }))
    ));
}

#[test]
fn welch_rejects_bad_segments_and_rates() {
    let x = gaussian(1000, 1);
    let bad_overlap = WelchOptions {
        overlap: 256,
        ..WelchOptions::default()
    };
    assert!(matches!(
        welch_psd(&x, FS_HZ, bad_overlap),
        Err(Error::InvalidArgument { .. })
    ));
    let zero = WelchOptions {
        segment_len: 0,
        overlap: 0,
        ..WelchOptions::default()
    };
    assert!(matches!(
        welch_psd(&x, FS_HZ, zero),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        welch_psd(&x, 0.0, WelchOptions::default()),
        Err(Error::InvalidArgument { .. })
    ));
    let msg = welch_psd(&x[..100], FS_HZ, WelchOptions::default())
        .map(|_| String::new())
        .unwrap_or_else(|e| e.to_string());
    assert!(msg.contains("256") && msg.contains("100"), "{msg}");
}

// ---------------------------------------------------------------------------------------------
// Properties

proptest! {
    // no failure file: the test binary's root is tests/tests.rs, which proptest cannot locate
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn any_finite_signal_gives_finite_stats_and_spectra(
        x in prop::collection::vec(-1e6f64..1e6, 1..300),
    ) {
        let s = Stats::of(&x).map_err(|e| TestCaseError::fail(e.to_string()))?;
        for v in [s.mean, s.rms, s.peak, s.peak_to_peak] {
            prop_assert!(v.is_finite());
        }
        for v in [s.crest_factor, s.skewness, s.kurtosis].into_iter().flatten() {
            prop_assert!(v.is_finite());
        }
        if let Some(k) = s.kurtosis {
            prop_assert!(k >= 1.0 - 1e-9); // Pearson kurtosis >= 1 for any distribution
        }
        let spec = amplitude_spectrum(&x, FS_HZ, SpectrumOptions::default())
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(spec.amplitude.iter().all(|v| v.is_finite()));
        let seg = x.len().min(64);
        let psd = welch_psd(&x, FS_HZ, WelchOptions { segment_len: seg, overlap: seg / 2, ..WelchOptions::default() })
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(psd.density.iter().all(|v| v.is_finite() && *v >= 0.0));
        let env = envelope(&x).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(env.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn packet_energy_is_preserved_for_lengths_that_are_multiples_of_2_pow_level(
        level in 1usize..=4,
        blocks in 1usize..=12,
        wavelet_index in 0usize..10,
        seed in any::<u64>(),
    ) {
        let wavelet = Wavelet::ALL[wavelet_index];
        // long enough for dwt_max_level to reach `level`
        let min_len = (wavelet.dec_len() - 1) << level;
        let n = ((min_len >> level) + blocks) << level;
        let x = gaussian(n, seed);
        let energy: f64 = x.iter().map(|v| v * v).sum();
        let wp = WaveletPacket::new(&x, wavelet, Mode::Periodization, level)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        for k in 1..=level {
            let total: f64 = wp.energies(k, Order::Natural)
                .map_err(|e| TestCaseError::fail(e.to_string()))?
                .iter()
                .sum();
            prop_assert!(rel(total, energy) <= 1e-12, "N={n} {wavelet} level {k}: {total} vs {energy}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// Any length (multiples of 2^level or not), level, wavelet and mode: the streamed / depth-first
    /// packet energies are those of the tree.
    #[test]
    fn packet_energies_equal_the_wavelet_packet_tree_for_any_length(
        n in 1usize..5000,
        level in 0usize..=5,
        wavelet_index in 0usize..10,
        periodization in any::<bool>(),
        multiple_of_2_pow_level in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let mode = if periodization { Mode::Periodization } else { Mode::Symmetric };
        // Multiples of 2^level up to 40 000: periodization streams those of 4096 samples or more.
        let n = if multiple_of_2_pow_level { ((8 * n) >> level).max(1) << level } else { n };
        let x = gaussian(n, seed);
        for order in [Order::Natural, Order::Frequency] {
            if let Some(e) = packet_vs_tree(&x, Wavelet::ALL[wavelet_index], mode, level, order, false) {
                prop_assert!(e <= 1e-12, "N={n} level {level}: {e:e}");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// Parseval: the rectangular-window amplitude spectrum carries the signal's mean square, for
    /// any length (odd, even, not a power of two) and any finite values.
    #[test]
    fn amplitude_spectrum_satisfies_parseval(x in proptest::collection::vec(-1.0e3f64..1.0e3, 2..700)) {
        use axlediag::dsp::spectrum::{Detrend, SpectrumOptions, amplitude_spectrum};
        use axlediag::dsp::window::Window;
        let s = amplitude_spectrum(&x, 4000.0, SpectrumOptions { window: Window::Rectangular, detrend: Detrend::None }).unwrap();
        let ms: f64 = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
        prop_assert!((s.mean_square() - ms).abs() <= 1e-9 * ms.max(1e-300), "{} vs {}", s.mean_square(), ms);
    }
}
