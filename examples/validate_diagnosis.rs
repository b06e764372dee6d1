//! Held-out validation of `diagnose`: recordings the signature library never saw,
//! made with seeds and parameters it does not use, diagnosed by the library code, scored against
//! their truth.
//!
//!     cargo run --release --example validate_diagnosis [-- --per-cell N --out DIR --signatures FILE --baseline --dump-features --repeat N]
//!
//! With `--repeat N`, each drive-coast-float case runs N such cycles in its 8 s (N drive→coast
//! reversals; the baseline, if any, keeps one).
//!
//! With `--baseline`, each held-out axle is also recorded when it was good (light wear drawn in
//! 0.012–0.03 mm, the same stiffness, damping, housing and noise level, its own seed), and the
//! diagnosis is calibrated with that baseline (`diagnose --baseline`).
//!
//! The held-out set differs from the library on purpose:
//! - seeds 70000+ (the library draws from seed 20261212, the bundled data uses 101–602);
//! - housing mode frequencies shifted by ±15 % (the library's draws stay within ±10 %);
//! - sensor noise ×0.3–3 (library ×0.5–2), a 1 % speed drift with a 4 s period (none in the library);
//! - k0 ×0.9–1.1 and ζ 0.03–0.08 drawn independently (within their stated ranges);
//! - backlash drawn log-uniformly inside each class, not on the library's grid.
//!
//! It prints, per cycle type, the confusion matrix (rows: true class; columns: the verdict's
//! class or `unresolved`), the share of verdicts whose possible classes hold the truth, the
//! accuracy of the most likely class, the mean log score of the class probabilities
//! (−ln P(true class): 1.10 for ⅓ each, 0 for certainty), the coverage of the backlash
//! intervals, and how well the
//! libraries tell their own signatures apart (the mean leave-one-draw-out accuracy of each pair
//! of classes at their middle levels, every segment combined: a ceiling for the held-out
//! accuracy); and writes `results.csv` (and, with `--dump-features`, every window's feature
//! vector as `features.jsonl`) into the output folder (default `out/validation`).

use axlediag::{
    Baseline, CycleKind, DiagnoseOptions, LibraryContext, SignatureConfig, SynthConfig,
    TorqueSchedule, WearClass, diagnose_calibrated, diagnose_measured, synthesize,
    synthesize_schedule,
};
use std::path::{Path, PathBuf};

use std::io::Write;

use axlediag::bench::{Rendered, SpeedDrift};

use axlediag::diagnose::measure;
use axlediag::model::params::{Damping, Stiffness};
use axlediag::model::schedule::TorquePhase;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Case {
    speed_rpm: f64,
    torque_nm: f64,
    cycle: CycleKind,
    class: WearClass,
    backlash_mm: f64,
    seed: u64,
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let per_cell: usize = flag("--per-cell").map_or(Ok(2), |v| v.parse())?;
    let with_baseline = args.iter().any(|a| a == "--baseline");
    // `--repeat N`: the drive-coast-float cases run N cycles in their 8 s (N drive→coast reversals).
    let repeat: usize = flag("--repeat").map_or(Ok(1), |v| v.parse())?;
    let out = PathBuf::from(flag("--out").unwrap_or_else(|| "out/validation".into()));
    std::fs::create_dir_all(&out)?;
    // `--dump-features`: every held-out window's feature vector, for studying the comparator.
    let mut dump = if args.iter().any(|a| a == "--dump-features") {
        Some(std::io::BufWriter::new(std::fs::File::create(
            out.join("features.jsonl"),
        )?))
    } else {
        None
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut ctx = LibraryContext::load_dir(&root.join("models"))?;
    if let Some(p) = flag("--signatures") {
        ctx.config = SignatureConfig::load(Path::new(&p))?;
    }
    let opts = DiagnoseOptions {
        cache_dir: Some(out.join("cache")),
        progress: axlediag::progress::Progress::none(),
    };
    let ops = [
        (1311.0, 284.0),
        (2304.0, 153.0),
        (2304.0, 76.5),
        (3686.0, 96.0),
    ];
    let ranges = [
        (WearClass::Light, 0.012_f64, 0.048_f64),
        (WearClass::Moderate, 0.06, 0.28),
        (WearClass::Severe, 0.33, 1.0),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(70_000);
    let mut cases = Vec::new();
    let mut seed = 70_001;
    for &(speed_rpm, torque_nm) in &ops {
        for cycle in [CycleKind::DriveCoastFloat, CycleKind::Constant] {
            for &(class, lo, hi) in &ranges {
                for _ in 0..per_cell {
                    let u: f64 = rng.random();
                    let backlash_mm = lo.ln() + u * (hi.ln() - lo.ln());
                    cases.push(Case {
                        speed_rpm,
                        torque_nm,
                        cycle,
                        class,
                        backlash_mm: backlash_mm.exp(),
                        seed,
                    });
                    seed += 1;
                }
            }
        }
    }
    let mut csv = String::from(
        "speed_rpm,torque_nm,cycle,true_class,true_backlash_mm,verdict_class,possible_classes,most_likely_class,p_true_class,backlash_mm,low_mm,high_mm,in_interval,moderate_severe_resolvable,seconds\n",
    );
    // [cycle][true][verdict: light, moderate, severe, unresolved]
    let mut confusion = [[[0usize; 4]; 3]; 2];
    let mut set_hits = [0usize; 2];
    let mut argmax_hits = [0usize; 2];
    let mut claimed = [0usize; 2];
    let mut claimed_right = [0usize; 2];
    let mut intervals = [0usize; 2];
    let mut covered = [0usize; 2];
    let mut n = [0usize; 2];
    let mut drive_ms_unresolvable = 0usize;
    // [cycle][pair: light–moderate, moderate–severe, light–severe]: sum of the library's own
    // leave-one-draw-out accuracy with every segment combined (what its features can tell apart).
    let mut self_accuracy = [[0.0f64; 3]; 2];
    // [cycle]: Σ −ln P(true class) (log score; ln 3 = 1.10 for "⅓ each").
    let mut log_score = [0.0f64; 2];
    // [cycle]: recordings the fit check says the model does not explain.
    let mut not_explained = [0usize; 2];
    for (i, c) in cases.iter().enumerate() {
        let mut draw = ChaCha8Rng::seed_from_u64(c.seed);
        let k0_factor = 0.9 + 0.2 * draw.random::<f64>();
        let zeta = 0.03 + 0.05 * draw.random::<f64>();
        // The held-out axle at wear level `b`.
        let axle = |b: f64| -> anyhow::Result<_> {
            let level = ctx.wear.level(None, Some(b))?;
            let worn = level.apply(&ctx.model, &ctx.wear.base_error_profile)?;
            let stiffness = Stiffness {
                k0_n_per_m: worn.stiffness().k0_n_per_m * k0_factor,
                ..*worn.stiffness()
            };
            let damping = Damping {
                zeta,
                ..*worn.damping()
            };
            let model =
                worn.with_dynamics(stiffness, damping, *worn.shaft_terms(), worn.step_s())?;
            Ok((level, model))
        };
        let (level, model) = axle(c.backlash_mm)?;
        let mut housing = ctx.housing.clone();
        for m in &mut housing.modes {
            m.frequency_hz *= if draw.random::<bool>() { 1.15 } else { 0.85 };
        }
        let cfg = SynthConfig {
            speed_rpm: c.speed_rpm,
            torque_nm: c.torque_nm,
            cycle: c.cycle,
            duration_s: 8.0,
            seed: c.seed,
            noise_scale: 0.3 * 10f64.powf(draw.random::<f64>()),
            drift: SpeedDrift {
                amplitude_percent: 1.0,
                period_s: 4.0,
            },
            ..SynthConfig::default()
        };
        let started = std::time::Instant::now();
        let schedule = match TorqueSchedule::named(cfg.cycle, cfg.torque_nm, cfg.duration_s) {
            TorqueSchedule::Cycle {
                phases,
                transition_s,
            } if repeat > 1 => TorqueSchedule::Cycle {
                phases: (0..repeat)
                    .flat_map(|_| phases.iter())
                    .map(|p| TorquePhase {
                        duration_s: p.duration_s / repeat as f64,
                        ..*p
                    })
                    .collect(),
                transition_s,
            },
            other => other,
        };
        let mut rec = synthesize_schedule(
            &model,
            &housing,
            Some(&level),
            &cfg,
            &schedule,
            Rendered::All,
        )?
        .recording;
        rec.source = PathBuf::from(format!("heldout_{i:03}"));
        let d = if with_baseline {
            // The same axle when it was good: light wear, its own noise and seed.
            let u: f64 = draw.random();
            let good_mm = (0.012f64.ln() + u * (0.03f64.ln() - 0.012f64.ln())).exp();
            let (good_level, good_model) = axle(good_mm)?;
            let good_cfg = SynthConfig {
                seed: c.seed + 500_000,
                ..cfg.clone()
            };
            let mut good =
                synthesize(&good_model, &housing, Some(&good_level), &good_cfg)?.recording;
            good.source = PathBuf::from(format!("heldout_{i:03}_baseline"));
            let baseline = Baseline::of(&good, &ctx)?;
            let m = measure(&rec, &ctx.feature_options(), &ctx.config)?;
            diagnose_calibrated(&rec.source, &m, &baseline, &ctx, &opts)?.0
        } else {
            let m = measure(&rec, &ctx.feature_options(), &ctx.config)?;
            let (d, _) = diagnose_measured(&rec.source, &m, &ctx, &opts)?;
            if let Some(dump) = dump.as_mut() {
                // One JSON line per held-out recording: its truth, library and window features.
                let line = serde_json::json!({
                    "case": i, "speed_rpm": c.speed_rpm, "torque_nm": c.torque_nm,
                    "cycle": if c.cycle == CycleKind::Constant { "drive" } else { "drive-coast-float" },
                    "true_class": c.class.as_str(), "true_backlash_mm": c.backlash_mm,
                    "library": d.library_key.digest(),
                    "segments": m.segments.iter().map(|s| &s.features).collect::<Vec<_>>(),
                });
                writeln!(dump, "{line}")?;
            }
            d
        };
        let secs = started.elapsed().as_secs_f64();
        let ci = usize::from(c.cycle == CycleKind::Constant);
        let t = WearClass::ALL
            .iter()
            .position(|x| *x == c.class)
            .unwrap_or(0);
        let v = &d.verdict;
        let col = v.class.map_or(3, |k| {
            WearClass::ALL.iter().position(|x| *x == k).unwrap_or(3)
        });
        confusion[ci][t][col] += 1;
        n[ci] += 1;
        if v.possible_classes.contains(&c.class) {
            set_hits[ci] += 1;
        }
        if v.most_likely_class == Some(c.class) {
            argmax_hits[ci] += 1;
        }
        if !v.fit.explained {
            not_explained[ci] += 1;
        }
        // A recording the model does not explain gets no probabilities: it scores as "⅓ each".
        log_score[ci] -= v
            .class_probability
            .map_or(1.0 / 3.0, |p| p[t])
            .max(1e-12)
            .ln();
        if let Some(k) = v.class {
            claimed[ci] += 1;
            if k == c.class {
                claimed_right[ci] += 1;
            }
        }
        let inside = v
            .backlash_interval_mm
            .map(|(lo, hi)| lo <= c.backlash_mm && c.backlash_mm <= hi);
        if let Some(inside) = inside {
            intervals[ci] += 1;
            covered[ci] += usize::from(inside);
        }
        let ms = d
            .observability
            .iter()
            .find(|o| o.a == WearClass::Moderate && o.b == WearClass::Severe)
            .is_some_and(|o| o.resolvable);
        if ci == 1 && !ms {
            drive_ms_unresolvable += 1;
        }
        for o in &d.observability {
            let pair = match (o.a, o.b) {
                (WearClass::Light, WearClass::Moderate) => 0,
                (WearClass::Moderate, WearClass::Severe) => 1,
                _ => 2,
            };
            self_accuracy[ci][pair] += o.accuracy;
        }
        let cyc = if ci == 0 {
            "drive-coast-float"
        } else {
            "drive"
        };
        println!(
            "{i:3} {cyc:17} {:5.0} rpm {:6.1} N·m  true {:8} b={:.3}  fit p {:.2e} reach {:.2} level {:.2} swap {}  → {}  ({secs:.1} s)",
            c.speed_rpm,
            c.torque_nm,
            c.class.as_str(),
            c.backlash_mm,
            v.fit.p_value,
            v.fit.range_excursion_max,
            v.fit.level_excursion_max,
            v.fit
                .swapped_channels
                .as_ref()
                .map_or("no".to_string(), |s| format!(
                    "{:.2}",
                    s.distance_reassigned / s.distance_as_mapped
                )),
            v.summary
        );
        csv.push_str(&format!(
            "{},{},{},{},{:.4},{},{},{},{:.4},{},{},{},{},{},{:.2}\n",
            c.speed_rpm,
            c.torque_nm,
            cyc,
            c.class.as_str(),
            c.backlash_mm,
            v.class.map_or("unresolved", |k| k.as_str()),
            v.possible_classes
                .iter()
                .map(|k| k.as_str())
                .collect::<Vec<_>>()
                .join("/"),
            v.most_likely_class.map_or("none", |k| k.as_str()),
            v.class_probability.map_or(f64::NAN, |p| p[t]),
            v.backlash_mm.map_or(String::new(), |b| format!("{b:.4}")),
            v.backlash_interval_mm
                .map_or(String::new(), |i| format!("{:.4}", i.0)),
            v.backlash_interval_mm
                .map_or(String::new(), |i| format!("{:.4}", i.1)),
            inside.map_or(String::new(), |x| x.to_string()),
            ms,
            secs
        ));
    }
    std::fs::write(out.join("results.csv"), csv)?;
    for (ci, name) in ["drive-coast-float", "drive only (constant torque)"]
        .iter()
        .enumerate()
    {
        println!("\n{name}: {} recordings", n[ci]);
        println!("  true \\ verdict   light  moderate  severe  unresolved");
        for (t, row) in confusion[ci].iter().enumerate() {
            println!(
                "  {:<15} {:>6} {:>9} {:>7} {:>11}",
                WearClass::ALL[t].as_str(),
                row[0],
                row[1],
                row[2],
                row[3]
            );
        }
        let pct = |a: usize, b: usize| {
            if b == 0 {
                "—".to_string()
            } else {
                format!("{:.0} % ({a}/{b})", 100.0 * a as f64 / b as f64)
            }
        };
        println!(
            "  explained by the model:        {}",
            pct(n[ci] - not_explained[ci], n[ci])
        );
        println!(
            "  classes claimed:               {}",
            pct(claimed[ci], n[ci])
        );
        println!(
            "  claimed class right:           {}",
            pct(claimed_right[ci], claimed[ci])
        );
        println!(
            "  truth among possible classes:  {}",
            pct(set_hits[ci], n[ci])
        );
        println!(
            "  most likely class right:       {}",
            pct(argmax_hits[ci], n[ci])
        );
        println!(
            "  truth inside the interval:     {}",
            pct(covered[ci], intervals[ci])
        );
        println!(
            "  mean log score −ln P(truth):   {:.2} (⅓ each: 1.10; lower is better)",
            log_score[ci] / n[ci].max(1) as f64
        );
        let mean = |pair: usize| 100.0 * self_accuracy[ci][pair] / n[ci].max(1) as f64;
        println!(
            "  library's own separation:      light–moderate {:.0} %, moderate–severe {:.0} %, light–severe {:.0} %",
            mean(0),
            mean(1),
            mean(2)
        );
    }
    println!(
        "\ndrive only: moderate vs severe reported not resolvable in {drive_ms_unresolvable} of {} recordings",
        n[1]
    );
    println!("wrote {}", out.join("results.csv").display());
    Ok(())
}
