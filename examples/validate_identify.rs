//! Held-out validation of `identify` and of a diagnosis against an identified axle model.
//!
//!     cargo run --release --example validate_identify [-- --axles N --rate-hz 4000 --out DIR --identify-only]
//!
//! Each held-out axle draws every nuisance parameter of the signature settings (stiffness,
//! damping, profile error, run-out, housing modes and gains, noise) from the population ranges
//! with seeds the libraries never use (90000+). It is recorded once in a calibration cycle at a
//! light assembly backlash (0.02–0.04 mm, passed to `identify` with an error of up to ±0.01 mm),
//! identified, then recorded in a drive-coast-float cycle at each class (light 0.02–0.04 mm,
//! moderate and severe log-uniform inside the class) and diagnosed twice: against the axle's
//! identified model (`--axle`) and against the population (no calibration).
//!
//! It prints the bias and spread of every identified parameter ((estimate − truth)/truth and the
//! z-score (estimate − truth)/σ), the share of draw ranges that hold the truth, and the confusion
//! matrices and scores of both diagnoses; and writes `identify.csv` and `diagnose.csv` to the
//! output folder (default `out/validate_identify`).

use std::io::Write;
use std::path::PathBuf;

use axlediag::bench::{Rendered, synthesize_schedule};
use axlediag::diagnose::{Draw, diagnose};
use axlediag::identify::{IdentifyOptions, identify};
use axlediag::model::params::GearModel;
use axlediag::{
    CycleKind, DiagnoseOptions, LibraryContext, SynthConfig, TorqueSchedule, WearClass,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn arg<T: std::str::FromStr>(args: &[String], flag: &str, default: T) -> T {
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The true value of each axle-model parameter name for `draw`.
fn truth(draw: &Draw, ctx: &LibraryContext, name: &str) -> Option<f64> {
    let mode =
        |s: &str| -> Option<usize> { s.strip_prefix("mode")?.parse::<usize>().ok().map(|m| m - 1) };
    match name {
        "k0_factor" => Some(draw.k0_factor),
        "zeta" => Some(draw.zeta),
        "error_factor" => Some(draw.error_factor),
        "runout_factor" => Some(draw.runout_factor),
        "gamma_factor" => Some(draw.gamma_factor),
        "noise_factor" => Some(draw.noise_factor),
        _ => {
            let parts: Vec<&str> = name.split('.').collect();
            match parts.as_slice() {
                ["error_factor", _] => Some(draw.error_factor),
                ["mode_frequency_factor", m] => Some(draw.mode_frequency_factor[mode(m)?]),
                ["mode_damping_factor", m] => Some(draw.mode_damping_factor[mode(m)?]),
                ["mode_gain_factor", s, m] => {
                    let i = ctx
                        .housing
                        .accelerometers
                        .iter()
                        .position(|a| a.name == *s)?;
                    Some(draw.mode_gain_factor[i][mode(m)?])
                }
                _ => None,
            }
        }
    }
}

#[allow(clippy::too_many_arguments)] // one synthesized recording: every knob of the held-out set
fn record(
    ctx: &LibraryContext,
    draw: &Draw,
    base: &GearModel,
    b_mm: f64,
    cycle: CycleKind,
    duration_s: f64,
    seed: u64,
    rate_hz: f64,
) -> anyhow::Result<axlediag::ingest::Recording> {
    let level = ctx.wear.level(None, Some(b_mm))?;
    let model = draw.model(base, &ctx.wear, b_mm, base.step_s())?;
    let housing = draw.housing(&ctx.housing);
    let cfg = SynthConfig {
        speed_rpm: 2304.0,
        torque_nm: 153.0,
        cycle,
        duration_s,
        seed,
        sample_rate_hz: rate_hz,
        noise_scale: draw.noise_factor,
        ..SynthConfig::default()
    };
    let schedule = TorqueSchedule::named(cycle, cfg.torque_nm, duration_s);
    Ok(synthesize_schedule(
        &model,
        &housing,
        Some(&level),
        &cfg,
        &schedule,
        Rendered::All,
    )?
    .recording)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let axles: usize = arg(&args, "--axles", 20);
    let rate_hz: f64 = arg(&args, "--rate-hz", 4000.0);
    // Only the identification's bias and spread (e.g. to decide what a new rate identifies).
    let identify_only = args.iter().any(|a| a == "--identify-only");
    // The first axle's index (to continue a run; the axles' seeds follow their index).
    let first: usize = arg(&args, "--first", 0);
    let out = PathBuf::from(arg(&args, "--out", "out/validate_identify".to_string()));
    std::fs::create_dir_all(&out)?;
    let ctx = LibraryContext::load_dir(std::path::Path::new("models"))?;
    // The held-out recordings are made at the model file's own step (5 µs), finer than the
    // libraries' 10 µs.
    let base = ctx.model.clone();
    let mut id_csv = std::fs::File::create(out.join("identify.csv"))?;
    writeln!(
        id_csv,
        "axle,parameter,truth,estimate,sigma,identified,draw_lo,draw_hi"
    )?;
    let mut dg_csv = std::fs::File::create(out.join("diagnose.csv"))?;
    writeln!(
        dg_csv,
        "axle,true_class,backlash_mm,library,explained,class,most_likely,p_true,possible,interval_lo,interval_hi"
    )?;
    let opts = DiagnoseOptions {
        cache_dir: Some(out.join("cache")),
        progress: axlediag::progress::Progress::none(),
    };
    let classes = [WearClass::Light, WearClass::Moderate, WearClass::Severe];
    // [library 0 = axle, 1 = population][true][verdict: light, moderate, severe, unresolved]
    let mut confusion = [[[0usize; 4]; 3]; 2];
    let mut most_likely_right = [0usize; 2];
    let mut possible_hold = [0usize; 2];
    let mut claims = [0usize; 2];
    let mut claims_right = [0usize; 2];
    let mut log_score = [0.0f64; 2];
    let mut explained = [0usize; 2];
    let mut interval_hold = [0usize; 2];
    let mut interval_given = [0usize; 2];
    let mut n_dx = 0usize;
    let mut errors: std::collections::BTreeMap<String, Vec<(f64, f64, bool, bool)>> =
        Default::default();
    let mut id_times = Vec::new();
    let mut id_failed = Vec::new();
    for a in first..axles {
        let mut cfg = ctx.config.clone();
        cfg.seed = 90_000 + a as u64;
        let draw = Draw::new(&cfg, &ctx.housing, 0);
        let mut rng = ChaCha8Rng::seed_from_u64(91_000 + a as u64);
        let b_cal = 0.02 + 0.02 * rng.random::<f64>();
        let b_told = (b_cal + 0.02 * (rng.random::<f64>() - 0.5)).max(0.012);
        let cal = record(
            &ctx,
            &draw,
            &base,
            b_cal,
            CycleKind::Calibration,
            36.0,
            92_000 + a as u64,
            rate_hz,
        )?;
        let t0 = std::time::Instant::now();
        let model = match identify(
            &cal,
            &ctx,
            &IdentifyOptions {
                backlash_mm: Some(b_told),
                ..IdentifyOptions::default()
            },
        ) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("axle {a}: identification failed: {e}");
                id_failed.push(a);
                continue;
            }
        };
        id_times.push(t0.elapsed().as_secs_f64());
        for p in &model.parameters {
            if let Some(t) = truth(&draw, &ctx, &p.name) {
                writeln!(
                    id_csv,
                    "{a},{},{t},{},{},{},{},{}",
                    p.name, p.value, p.sigma, p.identified, p.draw_range[0], p.draw_range[1]
                )?;
                let inside = t >= p.draw_range[0] && t <= p.draw_range[1];
                errors.entry(p.name.clone()).or_default().push((
                    p.value / t - 1.0,
                    (p.value - t) / p.sigma,
                    p.identified,
                    inside,
                ));
            }
        }
        eprintln!(
            "axle {a}: identified in {:.1} s; k0 {:.3} (truth {:.3}), ζ {:.4} ({:.4}), e_h2 {:.2} ({:.2})",
            id_times[id_times.len() - 1],
            model.get("k0_factor").map_or(f64::NAN, |p| p.value),
            draw.k0_factor,
            model.get("zeta").map_or(f64::NAN, |p| p.value),
            draw.zeta,
            model.get("error_factor.h2").map_or(f64::NAN, |p| p.value),
            draw.error_factor
        );
        for (ci, class) in classes.iter().enumerate().filter(|_| !identify_only) {
            let b = match class {
                WearClass::Light => 0.02 + 0.02 * rng.random::<f64>(),
                WearClass::Moderate => {
                    (0.06f64.ln() + (0.3f64.ln() - 0.06f64.ln()) * rng.random::<f64>()).exp()
                }
                WearClass::Severe => {
                    (0.32f64.ln() + (1.0f64.ln() - 0.32f64.ln()) * rng.random::<f64>()).exp()
                }
            };
            let mut rec = record(
                &ctx,
                &draw,
                &base,
                b,
                CycleKind::DriveCoastFloat,
                6.0,
                93_000 + 10 * a as u64 + ci as u64,
                rate_hz,
            )?;
            rec.source = PathBuf::from(format!("axle{a:02}_{class}"));
            for (li, lib) in ["axle", "population"].iter().enumerate() {
                let mut c = ctx.clone();
                c.axle = (li == 0).then(|| model.clone());
                let d = diagnose(&rec, &c, &opts)?;
                let v = &d.verdict;
                let col = v
                    .class
                    .map_or(3, |k| classes.iter().position(|x| *x == k).unwrap_or(3));
                confusion[li][ci][col] += 1;
                if v.fit.explained {
                    explained[li] += 1;
                }
                if v.most_likely_class == Some(*class) {
                    most_likely_right[li] += 1;
                }
                if v.possible_classes.contains(class) {
                    possible_hold[li] += 1;
                }
                if let Some(k) = v.class {
                    claims[li] += 1;
                    if k == *class {
                        claims_right[li] += 1;
                    }
                }
                let p_true = v.class_probability.map_or(f64::NAN, |p| p[ci]);
                if p_true.is_finite() {
                    log_score[li] += -p_true.max(1e-6).ln();
                }
                if let Some((lo, hi)) = v.backlash_interval_mm {
                    interval_given[li] += 1;
                    if b >= lo && b <= hi {
                        interval_hold[li] += 1;
                    }
                }
                let (lo, hi) = v.backlash_interval_mm.unwrap_or((f64::NAN, f64::NAN));
                writeln!(
                    dg_csv,
                    "{a},{class},{b:.4},{lib},{},{},{},{p_true:.4},{},{lo:.4},{hi:.4}",
                    v.fit.explained,
                    v.class.map_or("-".into(), |k| k.to_string()),
                    v.most_likely_class.map_or("-".into(), |k| k.to_string()),
                    v.possible_classes
                        .iter()
                        .map(|k| k.to_string())
                        .collect::<Vec<_>>()
                        .join("/")
                )?;
            }
            n_dx += 1;
        }
    }
    println!(
        "identification on axles {first}..{axles} held out, at {rate_hz} Hz (median {:.1} s each; failed: {id_failed:?})",
        {
            let mut t = id_times.clone();
            t.sort_by(f64::total_cmp);
            t.get(t.len() / 2).copied().unwrap_or(f64::NAN)
        }
    );
    println!(
        "  {:<34} {:>10} {:>10} {:>8} {:>8} {:>10} {:>10}",
        "parameter", "bias %", "spread %", "z mean", "z sd", "identified", "in range"
    );
    for (name, e) in &errors {
        let n = e.len() as f64;
        let bias = e.iter().map(|x| x.0).sum::<f64>() / n;
        let spread =
            (e.iter().map(|x| (x.0 - bias).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
        let zs: Vec<f64> = e.iter().map(|x| x.1).filter(|z| z.is_finite()).collect();
        let zm = zs.iter().sum::<f64>() / zs.len().max(1) as f64;
        let zsd = (zs.iter().map(|z| (z - zm).powi(2)).sum::<f64>()
            / (zs.len() as f64 - 1.0).max(1.0))
        .sqrt();
        let ident = e.iter().filter(|x| x.2).count();
        let inside = e.iter().filter(|x| x.3).count();
        println!(
            "  {name:<34} {:>10.1} {:>10.1} {zm:>8.2} {zsd:>8.2} {:>7}/{:<2} {:>7}/{:<2}",
            100.0 * bias,
            100.0 * spread,
            ident,
            e.len(),
            inside,
            e.len()
        );
    }
    if identify_only {
        return Ok(());
    }
    for (li, lib) in [
        "against the identified axle (--axle)",
        "against the population (no calibration)",
    ]
    .iter()
    .enumerate()
    {
        println!("diagnosis {lib}: {n_dx} recordings");
        println!("  true \\ verdict   light moderate severe unresolved");
        for (ci, class) in classes.iter().enumerate() {
            let r = confusion[li][ci];
            println!(
                "  {:<15} {:>6} {:>8} {:>6} {:>10}",
                class.to_string(),
                r[0],
                r[1],
                r[2],
                r[3]
            );
        }
        let n = n_dx as f64;
        println!(
            "  explained {:.0} %, most likely right {:.0} %, claimed {:.0} % (right {:.0} % of claims), possible classes hold the truth {:.0} %, backlash interval given for {} and holds the truth in {} of them, mean log score {:.2}",
            100.0 * explained[li] as f64 / n,
            100.0 * most_likely_right[li] as f64 / n,
            100.0 * claims[li] as f64 / n,
            100.0 * claims_right[li] as f64 / (claims[li].max(1)) as f64,
            100.0 * possible_hold[li] as f64 / n,
            interval_given[li],
            interval_hold[li],
            log_score[li] / n
        );
    }
    Ok(())
}
