//! The paper run's evidence: the drift-tolerant period detector, the ellipse criterion, the
//! back-flank strikes, one regime label from every code path, and paper.md's links.

use axlediag::model::chaos::{self, Lyapunov, Regime};
use axlediag::model::schedule::{CycleKind, OperatingPoint, TorqueSchedule};
use axlediag::model::shape::{self, ELLIPSE_FUNDAMENTAL_FRACTION};
use axlediag::model::simulate;
use axlediag::paper::{self, PaperOptions};

use crate::common;

#[test]
fn period_4_with_one_percent_drift_is_period_4() {
    // Four section points 0.3 apart (extent 1), each drifting linearly by 1 % over the window.
    let base = [[0.0, 0.0], [0.3, 1.0], [0.6, 0.2], [1.0, 0.8]];
    let n = chaos::CLASSIFY_WINDOW;
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let d = 0.01 * k as f64 / n as f64;
            [base[k % 4][0] + d, base[k % 4][1] - d]
        })
        .collect();
    let c = chaos::classify(&pts, 1.0, 1.0);
    assert_eq!(c.regime, Regime::Periodic { n: 4 });
    assert!(c.drift > chaos::POINT_TOLERANCE && c.drift <= chaos::DRIFT_TOLERANCE);
    // The exact test alone would not find it: no point comes back within the point tolerance.
    // A period-2 orbit whose two points sit 1.5 % apart alternates: it is period-2, not a
    // drifting period-1.
    let alt: Vec<[f64; 2]> = (0..n).map(|k| [0.015 * (k % 2) as f64, 0.0]).collect();
    assert_eq!(
        chaos::classify(&alt, 1.0, 1.0).regime,
        Regime::Periodic { n: 2 }
    );
}

#[test]
fn too_few_section_points_are_too_short_to_tell() {
    let pts = vec![[0.0, 0.0]; chaos::MIN_SECTION_POINTS - 1];
    let c = chaos::classify(&pts, 1.0, 1.0);
    assert_eq!(c.regime.label(), "too short to tell");
}

fn samples(f: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..20_000).map(|i| i as f64 * 1e-5).collect();
    let v = t.iter().map(|&t| f(t)).collect();
    (t, v)
}

#[test]
fn ellipse_puts_all_xdot_power_at_the_fundamental_and_a_two_loop_curve_does_not() {
    let w = 2.0 * std::f64::consts::PI * 100.0;
    // Ellipse: x = cos ωt, ẋ = −ω sin ωt.
    let (t, v) = samples(|t| -w * (w * t).sin());
    let f = shape::harmonic_power_fractions(&t, &v, 0.0, 100.0, 4).unwrap();
    assert!((f[0] - 1.0).abs() < 1e-9, "{f:?}");
    // x = cos ωt + 0.5 cos 2ωt draws a second loop: 1/(1 + 4·0.25) = 50 % at the fundamental.
    let (t, v) = samples(|t| -w * (w * t).sin() - w * (2.0 * w * t).sin());
    let f = shape::harmonic_power_fractions(&t, &v, 0.0, 100.0, 4).unwrap();
    assert!(
        (f[0] - 0.5).abs() < 1e-9 && (f[1] - 0.5).abs() < 1e-9,
        "{f:?}"
    );
    assert!(f[0] < ELLIPSE_FUNDAMENTAL_FRACTION);
}

#[test]
fn reversal_strike_energy_rises_from_0_1_to_1_mm_backlash() -> axlediag::Result<()> {
    // Measured behaviour (paper.md, 2 s runs): from b = 0.1 mm up the strike at the drive →
    // coast reversal grows with backlash (the teeth cross a wider gap under the reversed
    // torque); below 0.1 mm they rattle on the back flank in drive already and the first strike
    // after the torque turns negative is not ordered by b.
    let base = common::paper_model();
    let e: Vec<f64> = [0.1, 1.0]
        .iter()
        .map(|&b| {
            paper::reversal_impacts(&base, b, 0.6)
                .map(|r| r.impacts.at_reversal.map_or(0.0, |i| i.energy_j))
        })
        .collect::<axlediag::Result<_>>()?;
    assert!(e[1] > 2.0 * e[0], "reversal strike energies {e:?} J");
    Ok(())
}

#[test]
fn drive_coast_case_has_one_label_from_every_code_path() -> axlediag::Result<()> {
    let duration_s = 0.3;
    let model = common::paper_model().with_backlash_m(1e-3)?;
    let op = OperatingPoint::new(
        2304.0,
        TorqueSchedule::named(CycleKind::DriveCoast, 76.5, duration_s),
    )?;
    let traj = simulate::simulate(&model, &op, duration_s, 1)?;
    // `simulate` (with and without λ1) reads from half the run, `paper` from a tenth.
    let with_l = chaos::case_descriptors(&traj, &model, &op, 0.5 * duration_s, Lyapunov::Compute)?;
    let without = chaos::case_descriptors(&traj, &model, &op, 0.5 * duration_s, Lyapunov::Skip)?;
    let pc = paper::cases()
        .into_iter()
        .find(|c| c.id == "s7-reversal-b1.0")
        .ok_or(axlediag::Error::InvalidArgument {
            name: "case".into(),
            value: "s7-reversal-b1.0".into(),
            allowed: "a paper case".into(),
        })?;
    let dir = tempfile::tempdir().map_err(|e| axlediag::Error::io("tempdir", e))?;
    let opts = PaperOptions {
        duration_s,
        transient_s: 0.5 * duration_s,
        figures: false,
        sweep_steps: 2,
    };
    let p = paper::run_case(&common::paper_model(), &pc, &opts, dir.path())?;
    for d in [&with_l.regime, &without.regime, &p.descriptors.regime] {
        assert_eq!(d.label(), "non-stationary");
    }
    Ok(())
}

#[test]
fn every_link_in_paper_md_exists_and_the_plot_count_is_the_files_written() -> axlediag::Result<()> {
    let dir = tempfile::tempdir().map_err(|e| axlediag::Error::io("tempdir", e))?;
    let opts = PaperOptions {
        duration_s: 0.1,
        transient_s: 0.05,
        figures: true,
        sweep_steps: 2,
    };
    let run = paper::run(&common::paper_model(), &opts, dir.path())?;
    let md = std::fs::read_to_string(dir.path().join("paper.md"))
        .map_err(|e| axlediag::Error::io("paper.md", e))?;
    let links: Vec<&str> = md
        .split("](")
        .skip(1)
        .filter_map(|s| s.split(')').next())
        .collect();
    assert!(links.len() > 50, "{} links", links.len());
    for l in &links {
        assert!(
            dir.path().join(l).is_file(),
            "paper.md links to missing {l}"
        );
    }
    let written = std::fs::read_dir(dir.path())
        .map_err(|e| axlediag::Error::io(dir.path(), e))?
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.ends_with(".svg") || n.ends_with(".png")
        })
        .count();
    assert_eq!(run.plot_files().len(), written);
    Ok(())
}
