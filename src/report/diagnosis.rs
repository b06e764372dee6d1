//! The diagnosis report: `report.html` (self-contained) with its figures as SVG and PNG.
//!
//! Order on the page: the verdict; operating point and segments; measured against nearest-signature
//! spectra; the feature table with each feature's share of the distance; distance and posterior
//! against the wear grid; phase plane and 3-D trajectory of the nearest simulated signature.

use std::path::{Path, PathBuf};

use crate::diagnose::{Diagnosis, FitCheck, ReportEvidence};
use crate::error::Result;
use crate::ingest::ChannelKind;
use crate::model::wear::WearClass;
use crate::report::html::{HtmlPage, Tone};
use crate::report::plot::{LinePlot, Marker, Series, Trajectory3d, with_ext};

fn tone(d: &Diagnosis) -> Tone {
    if !d.verdict.fit.explained {
        return Tone::Bad;
    }
    match d.verdict.class {
        Some(WearClass::Light) => Tone::Good,
        Some(WearClass::Moderate) => Tone::Warn,
        Some(WearClass::Severe) => Tone::Bad,
        None => Tone::Neutral,
    }
}

fn f3(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "—".into()
    }
}

/// The recording's first accelerometer, from its analysis (channels in file order).
fn first_acc(an: &crate::features::Analysis) -> Option<String> {
    an.features
        .channels
        .iter()
        .find(|c| c.kind == ChannelKind::Acceleration)
        .map(|c| c.channel.clone())
}

/// What the comparison and the re-synthesized signature cover, in one sentence.
fn compared_text(ev: &ReportEvidence) -> String {
    let (t0, t1) = ev.compared_span_s;
    let left_out = if ev.segments_left_out > 0 {
        format!(
            "; the {} later segments are not compared (at most {} are; they enter the whole-recording features only)",
            ev.segments_left_out,
            crate::diagnose::MAX_COMPARED_SEGMENTS
        )
    } else {
        String::new()
    };
    format!(
        "Compared: the segments from {t0:.2} s to {t1:.2} s of the recording{left_out}. The nearest signature shown was re-synthesized over their schedule ({:.2} s of simulated bench), and its trajectory over {:.0} ms of the most telling segment.",
        ev.signature_s,
        1e3 * crate::diagnose::TRAJECTORY_S
    )
}

/// Writes `report.html` and its figures into `dir`; returns the page's path. `ev` is the nearest
/// signature's evidence, computed by [`crate::diagnose::report_evidence`].
///
/// # Errors
/// Plot and I/O errors, naming the file.
pub fn write(dir: &Path, d: &Diagnosis, ev: &ReportEvidence) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| crate::Error::io(dir, e))?;
    let name = d
        .source
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut page = HtmlPage::new(&format!("axlediag diagnosis — {name}"));
    let v = &d.verdict;
    let headline = match (v.class, v.most_likely_class) {
        (Some(c), _) => format!("{} wear", c.as_str().to_uppercase()),
        (None, None) => "NOT EXPLAINED BY THE MODEL: no wear class can be given".to_string(),
        (None, Some(most_likely)) => format!(
            "WEAR CLASS NOT RESOLVABLE: {} possible, most likely {}",
            v.possible_classes
                .iter()
                .map(|c| c.as_str())
                .collect::<Vec<_>>()
                .join(" or "),
            most_likely.as_str()
        ),
    };
    let mut lines = vec![v.summary.clone()];
    if let Some(p) = v.class_probability {
        lines.push(format!(
            "class probabilities: light {:.2}, moderate {:.2}, severe {:.2}",
            p[0], p[1], p[2]
        ));
    }
    if let Some(b) = &v.bound {
        lines.push(format!("what this recording can state: {b}"));
    }
    if let Some(a) = &v.advice {
        if v.fit.explained {
            lines.push(format!("to resolve it: {a}"));
        } else {
            lines.push(format!("likely causes: {a}"));
        }
    }
    page.verdict(tone(d), &headline, &lines);
    fit_section(&mut page, &v.fit, d.library_key.sample_rate_hz);
    page.note(&format!(
        "Recording {} · pinion {:.0} rpm · signature library of {} wear levels × {} nuisance draws ({}; built in {:.1} s) · axlediag {}",
        d.source.display(),
        d.speed_rpm,
        ev.grid_levels,
        ev.draws,
        match &d.library_cache {
            crate::diagnose::CacheStatus::Hit { .. } => "from the cache".to_string(),
            crate::diagnose::CacheStatus::Built { reason, .. } => format!("built: {reason}"),
        },
        d.library_build_s,
        d.axlediag_version
    ));
    if let Some(b) = &d.baseline {
        let pairs: Vec<String> = b
            .pairs
            .iter()
            .enumerate()
            .map(|(i, p)| match p {
                Some(j) => format!("segment {i} with baseline segment {j}"),
                None => format!("segment {i} uncalibrated (no baseline segment of its regime)"),
            })
            .collect();
        page.paragraph(&format!(
            "Calibrated by the baseline {}: features are differences recording − baseline, and the signatures' are the same differences against the reference signatures of each draw at b = {:.3} mm (a good axle). {}.",
            b.source.display(),
            b.reference_backlash_mm,
            pairs.join("; ")
        ));
    }

    // ---- operating point and segments
    page.heading("Operating point and segments");
    page.paragraph(&compared_text(ev));
    let rows: Vec<Vec<String>> = d
        .segments
        .iter()
        .map(|s| {
            let obs = |a: WearClass, b: WearClass| {
                s.observability
                    .iter()
                    .find(|o| o.a == a && o.b == b)
                    .map_or("—".to_string(), |o| {
                        format!(
                            "{:.2} {}",
                            o.accuracy,
                            if o.resolvable { "yes" } else { "no" }
                        )
                    })
            };
            let best = if s.posterior.is_empty() {
                "—".to_string()
            } else {
                let g = s
                    .posterior
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map_or(0, |(i, _)| i);
                format!("{} mm", d.grid_backlash_mm[g])
            };
            vec![
                format!("{} {}", s.index, s.regime.as_str()),
                format!("{:.2}–{:.2}", s.t_start_s, s.t_end_s),
                format!("{:.2}–{:.2}", s.window_s.0, s.window_s.1),
                format!("{:.1}", s.torque_nm),
                format!("{:.0}", s.speed_rpm),
                format!(
                    "{:.0}–{:.0} %",
                    100.0 * s.separated_fraction_range.0,
                    100.0 * s.separated_fraction_range.1
                ),
                obs(WearClass::Light, WearClass::Moderate),
                obs(WearClass::Moderate, WearClass::Severe),
                best,
                s.skipped.clone().unwrap_or_default(),
            ]
        })
        .collect();
    page.table(
        &[
            "segment",
            "span, s",
            "compared window, s",
            "torque, N·m",
            "speed, rpm",
            "teeth off the drive flank (library)",
            "light vs moderate resolvable",
            "moderate vs severe resolvable",
            "nearest level",
            "note",
        ],
        &rows,
    );
    page.note("Resolvable: leave-one-draw-out accuracy of the library's own signatures at this operating point (threshold in models/signature.toml). While the teeth never leave the drive flank the backlash leaves no trace in the signal (docs/diagnose.md).");
    let obs_rows: Vec<Vec<String>> = d
        .observability
        .iter()
        .map(|o| {
            vec![
                format!("{} vs {}", o.a, o.b),
                format!("{:.2}", o.accuracy),
                if o.resolvable { "yes" } else { "no" }.to_string(),
            ]
        })
        .collect();
    page.paragraph("All segments combined:");
    page.table(&["pair", "accuracy", "resolvable"], &obs_rows);

    // ---- spectra: measured vs nearest signature
    let (meas_an, sig_an, r) = (&ev.measured, &ev.signature, d.nearest.1);
    page.heading("Measured and nearest-signature spectra");
    if let Some(ch) = first_acc(meas_an) {
        let series = |an: &crate::features::Analysis, label: &str| {
            an.spectra.iter().find(|s| s.channel == ch).map(|s| Series {
                name: label.to_string(),
                points: an
                    .spectrum_freq_hz
                    .iter()
                    .zip(&s.amplitude)
                    .map(|(f, a)| (*f, *a))
                    .collect(),
            })
        };
        let mesh_hz = f64::from(ev.z_pinion) * d.speed_rpm / 60.0;
        let nyq = 0.5 * meas_an.features.sample_rate_hz;
        let markers = (1..=4)
            .map(|h| h as f64 * mesh_hz)
            .filter(|f| *f < nyq)
            .enumerate()
            .map(|(i, f)| Marker {
                x: f,
                label: format!("{}× mesh", i + 1),
            })
            .collect();
        let plot = LinePlot {
            title: format!(
                "{ch}: measured vs nearest signature (b = {} mm, draw {r})",
                ev.backlash_mm
            ),
            x_label: "frequency, Hz".into(),
            y_label: "amplitude (one-sided peak, Hann), m/s²".into(),
            series: [
                series(meas_an, "measured"),
                series(sig_an, "nearest signature"),
            ]
            .into_iter()
            .flatten()
            .collect(),
            markers,
            log_y: true,
            log_x: false,
        };
        let stem = dir.join("spectrum_vs_signature");
        plot.write(&stem)?;
        page.figure(
            &with_ext(&stem, "svg"),
            "Mean amplitude spectra of the whole recording and of the nearest signature (the signature is the model at this recording's speed and torque sequence, synthesized through the housing and analysed by the same code). The signature's absolute level depends on the transfer path, which the comparison does not use.",
        )?;
    }

    // ---- feature table
    page.heading("Features and their share of the distance");
    page.note("Each compared segment's features that weigh most for the best wear level against the most likely level of the runner-up class. Values are natural logs of transfer-invariant quantities (ratios to the channel RMS, energy fractions, kurtosis, crest factor, TSA metrics); the spread is over the library's nuisance draws; a share is the feature's part of the squared Mahalanobis distance.");
    let fs = d.library_key.sample_rate_hz;
    let mut frows = Vec::new();
    for s in &d.segments {
        for e in &s.evidence {
            frows.push(vec![
                format!("{} {}", s.index, s.regime.as_str()),
                feature_cell(&e.feature, fs),
                f3(e.measured),
                f3(e.best_mean),
                f3(e.spread),
                format!("{:.2}", e.share_best),
                format!("{:.2}", e.share_alternative),
            ]);
        }
    }
    page.table(
        &[
            "segment",
            "feature",
            "measured",
            "best level mean",
            "spread",
            "share, best",
            "share, runner-up",
        ],
        &frows,
    );

    // ---- distance and posterior vs wear
    page.heading("Distance and posterior across the wear grid");
    let grid = &d.grid_backlash_mm;
    let mut dseries: Vec<Series> = d
        .segments
        .iter()
        .filter(|s| !s.distance2.is_empty())
        .map(|s| Series {
            name: format!("segment {} ({})", s.index, s.regime.as_str()),
            points: grid
                .iter()
                .zip(&s.log_likelihood)
                .map(|(b, l)| (*b, -2.0 * l))
                .collect(),
        })
        .collect();
    let thresholds = vec![
        Marker {
            x: ev.light_max_backlash_mm,
            label: "light | moderate".into(),
        },
        Marker {
            x: ev.moderate_max_backlash_mm,
            label: "moderate | severe".into(),
        },
    ];
    let dplot = LinePlot {
        title: "Tempered squared distance of each segment to every wear level".into(),
        x_label: "total backlash b, mm".into(),
        y_label: "d² / temperature (−2 log-likelihood)".into(),
        series: std::mem::take(&mut dseries),
        markers: thresholds.clone(),
        log_y: true,
        log_x: true,
    };
    let stem = dir.join("distance_vs_wear");
    dplot.write(&stem)?;
    page.figure(
        &with_ext(&stem, "svg"),
        "Lower is closer. A flat curve means the segment cannot tell the wear levels apart.",
    )?;
    let pplot = LinePlot {
        title: "Posterior over the wear grid (all segments combined)".into(),
        x_label: "total backlash b, mm".into(),
        y_label: "posterior probability".into(),
        series: vec![Series {
            name: "posterior".into(),
            points: grid
                .iter()
                .zip(&d.posterior)
                .map(|(b, p)| (*b, *p))
                .collect(),
        }],
        markers: thresholds,
        log_y: false,
        log_x: true,
    };
    let stem = dir.join("posterior_vs_wear");
    pplot.write(&stem)?;
    let caption = format!(
        "Flat prior over the grid; segments multiply, and their summed log-likelihood is divided \
         by {:.1}, the scale at which the library's own left-out signatures get honest class \
         probabilities (best log score).",
        d.likelihood_scale
    );
    page.figure(&with_ext(&stem, "svg"), &caption)?;

    // ---- phase plane and 3-D trajectory of the nearest signature
    page.heading("Nearest simulated signature: phase plane and 3-D trajectory");
    if let Some(tr) = &ev.trajectory {
        let (seg, t0, t1, pts) = (tr, tr.t0_s, tr.t1_s, tr.points.clone());
        let b = ev.backlash_mm;
        let phase = LinePlot {
            title: format!(
                "Phase plane, segment {} ({}), b = {b} mm, {:.0} ms from its start",
                seg.segment,
                seg.regime.as_str(),
                1e3 * (t1 - t0)
            ),
            x_label: "dynamic transmission error x, mm".into(),
            y_label: "relative velocity ẋ, m/s".into(),
            series: vec![Series {
                name: "x, ẋ".into(),
                points: pts.iter().map(|p| (p.0, p.1)).collect(),
            }],
            markers: vec![
                Marker {
                    x: -0.5 * b,
                    label: "−b/2".into(),
                },
                Marker {
                    x: 0.5 * b,
                    label: "+b/2".into(),
                },
            ],
            log_y: false,
            log_x: false,
        };
        let stem = dir.join("signature_phase_plane");
        phase.write(&stem)?;
        page.figure(
            &with_ext(&stem, "svg"),
            "The nearest signature's model state right after the segment starts; the markers are the flank positions ±b/2 (the teeth are apart between them).",
        )?;
        let t3 = Trajectory3d {
            title: format!(
                "3-D trajectory (x, ẋ, t), segment {}, b = {b} mm",
                seg.segment
            ),
            labels: ["x, mm".into(), "ẋ, m/s".into(), "t, s".into()],
            points: pts,
        };
        let stem = dir.join("signature_trajectory_3d");
        t3.write(&stem)?;
        page.figure(&with_ext(&stem, "svg"), "The same stretch against time.")?;
    }
    page.note("Method: docs/diagnose.md. Every number on this page was computed from this recording and the signature library; none is a placeholder.");
    let path = dir.join("report.html");
    page.write(&path)?;
    Ok(path)
}

/// The fit check, shown before anything that depends on it.
fn fit_section(page: &mut HtmlPage, fit: &FitCheck, fs: f64) {
    page.heading("Fit check: can the model produce this recording?");
    page.paragraph(&format!(
        "{}: distance to the nearest wear level {:.1}, p = {:.2e} against the library's own \
         left-out signatures (scaled χ² with ν = {:.1} effective features, fitted on {}; their \
         largest distance {:.1}); a recording is not explained below p = {:.0e}, with a level \
         more than {:.1}× outside the library's range, or with its accelerometers fitting better \
         in another order.",
        if fit.explained {
            "Explained"
        } else {
            "NOT EXPLAINED"
        },
        fit.statistic,
        fit.p_value,
        fit.effective_features,
        fit.reference_signatures,
        fit.reference_max,
        fit.threshold,
        crate::diagnose::LEVEL_MARGIN.exp()
    ));
    let rows: Vec<Vec<String>> = fit
        .level_excursions
        .iter()
        .chain(&fit.worst_features)
        .map(|d| {
            vec![
                d.segment.to_string(),
                feature_cell(&d.feature, fs),
                format!("{:.3}", d.measured),
                format!("{:.3} … {:.3}", d.library_low, d.library_high),
                format!("{:+.2}", d.deviation),
            ]
        })
        .collect();
    page.table(
        &[
            "segment",
            "feature (natural log)",
            "recording",
            "library range",
            "deviation (spreads; levels: ln outside the range)",
        ],
        &rows,
    );
    if !fit.likely_causes.is_empty() {
        page.paragraph(&format!("Likely causes: {}.", fit.likely_causes.join("; ")));
    }
}

/// A feature for people, with the comparator's key beside it (what `diagnosis.json` holds):
/// `acc_ring: wavelet band 3 (750–1000 Hz) [acc_ring.wp3_band3]`.
fn feature_cell(key: &str, sample_rate_hz: f64) -> String {
    let readable = crate::diagnose::readable_feature_name(key, sample_rate_hz);
    if readable == key {
        key.to_string()
    } else {
        format!("{readable} [{key}]")
    }
}
