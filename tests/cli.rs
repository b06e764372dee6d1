//! End-to-end runs of the `axlediag` binary: model commands at short durations and bad input.

use crate::common::{axlediag, text};

#[test]
fn simulate_writes_timeseries_summary_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let root = crate::common::root();
    let model = root.join("models/hypoid-9x43.toml");
    let o = axlediag(
        &[
            "simulate",
            "--model",
            model.to_str().unwrap(),
            "--speed-rpm",
            "1311",
            "--torque-nm",
            "284",
            "--backlash-mm",
            "0.1",
            "--duration-s",
            "0.2",
            "--out",
            "run",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let out = dir.path().join("run");
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert_eq!(
        header,
        "t_s,theta_p_rad,thetadot_p_rad_s,theta_g_rad,thetadot_g_rad_s,x_m,xdot_m_s,xddot_m_s2,force_n,contact,torque_in_nm"
    );
    // 0.2 s at the default 20 kHz: 4001 rows + header.
    assert_eq!(csv.lines().count(), 4002);
    // x sits on a ~100 µm static deflection: its vibration needs more than 10 significant
    // digits. Round-trip formatting writes up to 17; most rows need 15 or more.
    let digits = |f: &str| {
        let mantissa = f.split('e').next().unwrap_or("");
        mantissa.chars().filter(char::is_ascii_digit).count()
    };
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let long = rows
        .iter()
        .filter(|r| digits(r.split(',').nth(5).unwrap_or("")) >= 15)
        .count();
    assert!(
        long * 10 >= rows.len() * 9,
        "{long} of {} x_m fields with ≥ 15 digits",
        rows.len()
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["descriptors"]["regime"]["kind"], "periodic");
    assert_eq!(summary["descriptors"]["regime"]["n"], 1);
    assert!((summary["model"]["backlash_m"].as_f64().unwrap() - 1e-4).abs() < 1e-15);
    for f in [
        "xdot_time",
        "xdot_spectrum",
        "phase_plane",
        "trajectory_3d",
        "poincare",
    ] {
        for ext in ["svg", "png"] {
            let p = out.join(format!("{f}.{ext}"));
            assert!(
                std::fs::metadata(&p)
                    .map(|m| m.len() > 1000)
                    .unwrap_or(false),
                "{} missing or empty",
                p.display()
            );
        }
    }
    // A PNG, not an empty canvas: the file starts with the PNG signature.
    let png = std::fs::read(out.join("phase_plane.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn sweep_writes_regime_table_and_bifurcation_diagram() {
    let dir = tempfile::tempdir().unwrap();
    let o = axlediag(
        &[
            "sweep",
            "--param",
            "backlash-mm",
            "--from",
            "0.01",
            "--to",
            "1",
            "--steps",
            "4",
            "--log",
            "--speed-rpm",
            "1311",
            "--torque-nm",
            "284",
            "--duration-s",
            "0.15",
            "--out",
            "sw",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(dir.path().join("sw/regimes.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 5, "{csv}");
    assert!(rows[0].starts_with("backlash-mm,regime,period"));
    for r in &rows[1..] {
        assert!(
            r.contains(",period-1,1,"),
            "1311 rpm / 284 N·m is period-1 at every backlash: {r}"
        );
    }
    assert!(
        dir.path().join("sw/bifurcation.png").exists()
            && dir.path().join("sw/bifurcation.svg").exists()
    );
}

#[test]
fn paper_writes_cases_claims_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let o = axlediag(&["paper", "--duration-s", "0.3", "--out", "p"], dir.path());
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(dir.path().join("p/paper.md")).unwrap();
    assert!(md.contains("## The paper's claims against the model"));
    assert!(md.contains("fig04-05") && md.contains("fig14-15"));
    let cases = std::fs::read_to_string(dir.path().join("p/cases.csv")).unwrap();
    assert_eq!(cases.lines().count(), 1 + axlediag::paper::cases().len());
    for id in [
        "fig04-05", "fig06-07", "fig08-09", "fig10-11", "fig12-13", "fig14-15",
    ] {
        for f in ["phase_plane", "trajectory_3d", "xdot_time", "xdot_spectrum"] {
            assert!(
                dir.path().join(format!("p/{id}_{f}.png")).exists(),
                "{id}_{f}.png"
            );
        }
    }
}

#[test]
fn bad_flag_names_the_value_and_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let o = axlediag(
        &[
            "simulate",
            "--speed-rpm",
            "-5",
            "--duration-s",
            "0.01",
            "--out",
            "x",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let t = text(&o);
    assert!(
        t.contains("speed-rpm") && t.contains("-5") && t.contains("20000"),
        "{t}"
    );

    let o = axlediag(
        &[
            "simulate",
            "--step-us",
            "400",
            "--duration-s",
            "0.01",
            "--out",
            "x",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let t = text(&o);
    assert!(t.contains("400") && t.contains("unstable"), "{t}");

    let o = axlediag(
        &[
            "simulate",
            "--backlash-mm",
            "50",
            "--duration-s",
            "0.01",
            "--out",
            "x",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    // The library names its parameter (`backlash_mm`); the binary names the flag the user typed.
    assert!(
        text(&o).contains("invalid backlash-mm = 50: expected 0 ≤ backlash-mm ≤ 10 mm"),
        "{}",
        text(&o)
    );

    let o = axlediag(
        &["synth", "--drift-percent", "50", "--out", "x.wav"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("invalid drift-percent = 50: expected 0 ≤ drift-percent ≤ 10 %"),
        "{}",
        text(&o)
    );
}

#[test]
fn library_range_errors_name_the_parameter_not_a_flag() {
    let model = crate::common::paper_model();
    match model.with_backlash_m(50e-3) {
        Err(axlediag::Error::InvalidArgument { name, .. }) => assert_eq!(name, "backlash_mm"),
        other => panic!("expected InvalidArgument, got {other:?}"),
    }
    let cfg = axlediag::bench::SynthConfig {
        noise_scale: 1000.0,
        ..axlediag::bench::SynthConfig::default()
    };
    let housing =
        axlediag::bench::Housing::load(&crate::common::root().join("models/housing-9x43.toml"))
            .expect("bundled housing loads");
    match axlediag::bench::synthesize(&model, &housing, None, &cfg) {
        Err(axlediag::Error::InvalidArgument { name, .. }) => assert_eq!(name, "noise_scale"),
        other => panic!("expected InvalidArgument, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn bad_model_file_names_file_key_and_range() {
    let dir = tempfile::tempdir().unwrap();
    let good =
        std::fs::read_to_string(crate::common::root().join("models/hypoid-9x43.toml")).unwrap();
    let bad = dir.path().join("neg.toml");
    std::fs::write(
        &bad,
        good.replace("j_gear_kg_m2 = 0.0125", "j_gear_kg_m2 = -1"),
    )
    .unwrap();
    let o = axlediag(
        &[
            "simulate",
            "--model",
            bad.to_str().unwrap(),
            "--duration-s",
            "0.01",
            "--out",
            "x",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let t = text(&o);
    assert!(
        t.contains("neg.toml") && t.contains("inertia.j_gear_kg_m2") && t.contains("-1"),
        "{t}"
    );

    let o = axlediag(
        &[
            "simulate",
            "--model",
            "missing.toml",
            "--duration-s",
            "0.01",
            "--out",
            "x",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("missing.toml"), "{}", text(&o));
}

#[test]
fn analyze_folder_reports_every_recording_and_goes_on_past_a_bad_file() {
    let dir = tempfile::tempdir().unwrap();
    let data = crate::common::root().join("data");
    let input = dir.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    for stem in ["light_2304rpm_76nm_dcf", "severe_2304rpm_76nm_dcf"] {
        for ext in ["wav", "toml"] {
            std::fs::copy(
                data.join(format!("{stem}.{ext}")),
                input.join(format!("{stem}.{ext}")),
            )
            .unwrap();
        }
    }
    // A truncated copy: a header that promises more data than the file holds.
    let bytes = std::fs::read(data.join("light_2304rpm_76nm_dcf.wav")).unwrap();
    std::fs::write(input.join("broken.wav"), &bytes[..bytes.len() / 3]).unwrap();
    std::fs::copy(
        data.join("light_2304rpm_76nm_dcf.toml"),
        input.join("broken.toml"),
    )
    .unwrap();
    let o = axlediag(&["analyze", "in", "--no-plots", "--out", "res"], dir.path());
    assert_eq!(
        o.status.code(),
        Some(1),
        "a failed file makes exit code 1: {}",
        text(&o)
    );
    let t = text(&o);
    assert!(
        t.contains("broken.wav") && t.contains("3 recording(s), 1 failed"),
        "{t}"
    );
    let summary = std::fs::read_to_string(dir.path().join("res/summary.csv")).unwrap();
    assert_eq!(
        summary.lines().filter(|l| l.contains(",ok,")).count(),
        6,
        "3 accelerometers × 2 good files: {summary}"
    );
    assert!(
        summary.lines().any(|l| l.starts_with("broken.wav,failed,")),
        "{summary}"
    );
    for stem in ["light_2304rpm_76nm_dcf", "severe_2304rpm_76nm_dcf"] {
        assert!(
            dir.path()
                .join(format!("res/{stem}/features.json"))
                .exists()
        );
    }
}

// ---------------------------------------------------------------- bounds and messages

/// `axlediag <args>` in a temp folder: exit code 2 and stderr, which must say every needle.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let start = std::time::Instant::now();
    let o = axlediag(args, dir.path());
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
    for n in needles {
        assert!(t.contains(n), "{args:?}: `{t}` lacks `{n}`");
    }
    assert!(
        start.elapsed().as_secs() < 30,
        "{args:?} was not refused at once"
    );
    t
}

#[test]
fn tooth_counts_outside_3_to_500_are_refused_before_any_allocation() {
    let wav = crate::common::root().join("data/light_2304rpm_76nm_dcf.wav");
    let wav = wav.to_str().unwrap();
    for (flag, z) in [
        ("--pinion-teeth", "100000"),
        ("--pinion-teeth", "4294967295"),
        ("--pinion-teeth", "2"),
        ("--gear-teeth", "100000"),
    ] {
        refused(
            &["analyze", wav, flag, z, "--no-plots", "--out", "o"],
            &[flag, z, "3 ≤ teeth ≤ 500"],
        );
    }
}

#[test]
fn a_hop_under_a_tenth_of_the_block_is_refused() {
    let wav = crate::common::root().join("data/light_2304rpm_76nm_dcf.wav");
    refused(
        &[
            "analyze",
            wav.to_str().unwrap(),
            "--block-s",
            "1",
            "--hop-s",
            "0.001",
            "--no-plots",
            "--out",
            "o",
        ],
        &["--hop-s = 0.001", "0.1 s ≤ --hop-s", "90 % overlap"],
    );
}

#[test]
fn a_negative_torque_keeps_its_sign_in_the_message() {
    let t = refused(
        &["simulate", "--torque-nm", "-1e9", "--duration-s", "0.01"],
        &["torque-nm = -1e9", "-100000 ≤ torque-nm ≤ 100000"],
    );
    assert!(!t.contains("1000000000"), "{t}");
}

#[test]
fn a_negative_duration_is_blamed_on_the_duration() {
    for cmd in ["simulate", "sweep"] {
        let mut args = vec![cmd, "--duration-s", "-1"];
        if cmd == "sweep" {
            args.extend(["--param", "backlash-mm", "--from", "0.1", "--to", "0.2"]);
        }
        let t = refused(&args, &["duration-s = -1"]);
        assert!(!t.contains("transient"), "{cmd}: {t}");
    }
}

#[test]
fn huge_and_tiny_values_are_printed_compactly() {
    let t = refused(
        &["simulate", "--speed-rpm", "1e308", "--duration-s", "0.01"],
        &["speed-rpm = 1e308"],
    );
    assert!(t.len() < 400, "{t}");
    let wav = crate::common::root().join("data/light_2304rpm_76nm_dcf.wav");
    let t = refused(
        &[
            "analyze",
            wav.to_str().unwrap(),
            "--speed-rpm",
            "1e-300",
            "--no-plots",
        ],
        &["--speed-rpm = 1e-300", "1 ≤ --speed-rpm ≤ 30000 rpm"],
    );
    assert!(t.len() < 400, "{t}");
}

#[test]
fn compare_refuses_a_wear_class_and_a_backlash_of_another_class() {
    let wav = crate::common::root().join("data/moderate_2304rpm_76nm_dcf.wav");
    refused(
        &[
            "compare",
            wav.to_str().unwrap(),
            "--wear",
            "severe",
            "--backlash-mm",
            "0.1",
            "--out",
            "o",
        ],
        &[
            "--backlash-mm = 0.1",
            "moderate wear",
            "0.3 < b ≤ 1 mm for --wear severe",
        ],
    );
}

#[test]
fn spectrum_plot_options_are_checked_and_the_default_range_follows_the_mesh() {
    use axlediag::report::analysis::SpectrumView;
    let wav = crate::common::root().join("data/light_2304rpm_76nm_dcf.wav");
    refused(
        &[
            "analyze",
            wav.to_str().unwrap(),
            "--spectrum-max-hz=-5",
            "--out",
            "o",
        ],
        &["--spectrum-max-hz = -5", "a frequency > 0 Hz"],
    );
    // 48 kHz, mesh 345.6 Hz: the axis ends at 10 × the mesh, not at 24 kHz; at 4 kHz at Nyquist.
    let v = SpectrumView::default();
    assert!((v.top_hz(345.6, 48_000.0) - 3456.0).abs() < 1e-9);
    assert_eq!(v.top_hz(345.6, 4000.0), 2000.0);
    let asked = SpectrumView {
        max_hz: Some(30_000.0),
        ..SpectrumView::default()
    };
    assert_eq!(asked.top_hz(345.6, 48_000.0), 24_000.0);
    // dB and a log frequency axis draw.
    let dir = tempfile::tempdir().unwrap();
    let o = axlediag(
        &[
            "analyze",
            wav.to_str().unwrap(),
            "--spectrum-db",
            "--spectrum-log-freq",
            "--out",
            "o",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let svg = std::fs::read_to_string(dir.path().join("o/spectrum_acc_pinion.svg")).unwrap();
    assert!(svg.contains("dB re 1 m/s^2"), "the dB axis is labelled");
}

#[test]
fn a_missing_file_is_named_once_in_its_message() {
    let t = refused(&["analyze", "nope.wav", "--out", "o"], &["nope.wav"]);
    assert_eq!(t.matches("nope.wav").count(), 1, "{t}");
}

#[test]
fn simulate_picks_a_csv_rate_its_step_allows_and_names_the_allowed_ones() {
    // A 100 µs step integrates at 10 kHz: without --sample-rate-hz every step is written.
    let dir = tempfile::tempdir().unwrap();
    let o = axlediag(
        &[
            "simulate",
            "--step-us",
            "100",
            "--duration-s",
            "0.1",
            "--no-lyapunov",
            "--out",
            "s",
        ],
        dir.path(),
    );
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("rows at 10000 Hz"), "{t}");
    // A rate that does not divide the integration rate is refused with rates that do.
    refused(
        &[
            "simulate",
            "--sample-rate-hz",
            "30000",
            "--duration-s",
            "0.1",
            "--out",
            "s",
        ],
        &[
            "--sample-rate-hz = 30000",
            "200000 Hz divided by an integer",
            "100000",
        ],
    );
}
