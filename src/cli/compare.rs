//! `axlediag compare`: the model at a recording's own operating point and torque sequence, at a
//! chosen wear level, synthesized through the housing and analysed by the same code, side by side
//! with the bench: spectra overlay, order table, indicator table, segment features, report.html.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use crate::cli::diagnose::LibraryArgs;
use crate::cli::synth::WearFlag;
use axlediag::diagnose::compare_to_model;
use axlediag::dsp::order::OrderName;
use axlediag::ingest::{ChannelKind, ReadOptions};
use axlediag::report::compare::write_comparison;

/// Flags of `compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The bench recording (.wav, .csv, .csv.gz, .tdms, .uff, .mf4).
    pub input: PathBuf,
    /// Total backlash of the model, mm (the other wear effects follow models/wear.toml).
    #[arg(long)]
    pub backlash_mm: Option<f64>,
    /// Wear class of the model (its representative level in models/wear.toml).
    #[arg(long, value_enum)]
    pub wear: Option<WearFlag>,
    /// Model, housing, wear and signature settings (the cache flags are not used here).
    #[command(flatten)]
    pub library: LibraryArgs,
    /// Channel map (TOML) instead of the sidecar.
    #[arg(long)]
    pub channels: Option<PathBuf>,
    /// Sample rate, Hz (CSV without a time_s column).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Speed and torque for recordings without a tacho or a torque channel.
    #[command(flatten)]
    pub stated: crate::cli::StatedArgs,
    /// Seed of the model recording's sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
}

/// Runs `compare`.
///
/// # Errors
/// Bad flags, unreadable files, model and analysis failures, output errors.
pub fn run(a: &CompareArgs) -> anyhow::Result<ExitCode> {
    let ctx = a.library.context()?;
    let level = ctx.wear.level(a.wear.map(WearFlag::class), a.backlash_mm)?;
    // Both flags must name the same wear: `--wear severe --backlash-mm 0.1` would compare a model
    // labelled with one class against another's backlash.
    if let (Some(asked), Some(b)) = (level.requested_class, a.backlash_mm)
        && level.class != asked
    {
        let (lo, hi) = ctx.wear.class_range_mm(asked);
        return Err(crate::cli::bad_flag(
            "--backlash-mm",
            format!(
                "{b} (with --wear {asked}: that backlash is {} wear)",
                level.class
            ),
            &format!(
                "{lo} < b ≤ {hi} mm for --wear {asked}, or only one of --wear and --backlash-mm"
            ),
        ));
    }
    let stated = a.stated.stated()?;
    let rec = crate::cli::read_stated(
        &a.input,
        &ReadOptions {
            channel_map: a.channels.clone(),
            rate_hz: a.rate_hz,
        },
        &stated,
    )?;
    let fopts = stated.feature_options(ctx.feature_options());
    let cmp = compare_to_model(&rec, &ctx, &level, a.seed, &fopts)
        .with_context(|| format!("comparing {} with the model", a.input.display()))?;
    let report = write_comparison(&a.out, &a.input, &cmp)?;
    let (orders, speed, bench_m, bench_an) =
        (&cmp.orders, cmp.speed_rpm, &cmp.bench_measured, &cmp.bench);
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6e}"));
    println!(
        "compare {}: model at {:.0} rpm, {} segment(s) ({}), wear {} (b = {:.3} mm)",
        a.input.display(),
        speed,
        bench_m.segments.len(),
        bench_m
            .segments
            .iter()
            .map(|s| s.regime.as_str())
            .collect::<Vec<_>>()
            .join("-"),
        level.class,
        level.effects.backlash_mm
    );
    if let Some(c) = bench_an
        .features
        .channels
        .iter()
        .find(|c| c.kind == ChannelKind::Acceleration)
    {
        for n in [OrderName::Mesh1x, OrderName::Mesh2x, OrderName::Mesh0_5x] {
            if let Some(r) = orders
                .iter()
                .find(|r| r.channel == c.channel && r.order_name == n.as_str())
            {
                println!(
                    "  {} {:<10} bench {:>11}  model {:>11}  model/bench {}",
                    r.channel,
                    n,
                    opt(r.bench),
                    opt(r.model),
                    r.model_over_bench_db
                        .map_or("—".into(), |v| format!("{v:+.1} dB"))
                );
            }
        }
    }
    println!("  wrote {}", a.out.join("compare.json").display());
    println!("  wrote {}", report.display());
    Ok(ExitCode::SUCCESS)
}
