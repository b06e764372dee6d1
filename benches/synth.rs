//! Speed of bench-recording synthesis as the signature library runs it: a 4 s drive-coast-float
//! cycle at 2304 rpm, model step 10 µs (decimation 25 to 4 kHz), lean (accelerometers, input
//! torque, tacho) against all 11 channels.
//!
//! Run: `cargo bench --bench synth`.

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use axlediag::{CycleKind, GearModel, Housing, SynthConfig, TorqueSchedule, synthesize_schedule};
use std::hint::black_box;
use std::path::Path;

use axlediag::bench::Rendered;

use criterion::{Criterion, criterion_group, criterion_main};

const DUR_S: f64 = 4.0;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = GearModel::load(&root.join("models/hypoid-9x43.toml")).expect("bundled model");
    let model = model
        .with_integrator(model.integrator(), 10e-6)
        .expect("stable at 10 µs");
    let housing = Housing::load(&root.join("models/housing-9x43.toml")).expect("bundled housing");
    let cfg = SynthConfig {
        cycle: CycleKind::DriveCoastFloat,
        duration_s: DUR_S,
        sample_rate_hz: 4000.0,
        ..SynthConfig::default()
    };
    let schedule = TorqueSchedule::named(cfg.cycle, cfg.torque_nm, cfg.duration_s);
    let mut g = c.benchmark_group("synth");
    g.sample_size(10);
    for (name, rendered) in [
        ("4s_dcf_10us_lean", Rendered::Lean),
        ("4s_dcf_10us_all", Rendered::All),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                synthesize_schedule(&model, &housing, None, &cfg, black_box(&schedule), rendered)
                    .expect("synthesis")
                    .recording
                    .frames()
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    // No criterion plots: they need system fonts, which the bench machine may lack.
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
