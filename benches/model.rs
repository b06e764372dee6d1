//! Speed of the gear model: RK4 steps per second of the 4-state Eq. 4 (no observer work), the
//! reduced form, and a whole `paper` run (13 cases, descriptors, Lyapunov exponents, figures).
//!
//! Run: `cargo bench --bench model`. Peer: tools/peer_rk4.py (numpy loop, numba, scipy solve_ivp).

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use axlediag::{GearModel, OperatingPoint};
use std::hint::black_box;

use axlediag::model::integrate;

use axlediag::model::simulate::{self, PairSystem, ReducedSystem};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const STEPS: usize = 200_000;

fn model() -> GearModel {
    GearModel::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/hypoid-9x43.toml"
    )))
    .expect("bundled model")
}

fn reference_like() -> GearModel {
    // The peer script's configuration: sine stiffness, 4 error harmonics (../shared/reference).
    let m = model()
        .with_stiffness_form(axlediag::model::params::StiffnessForm::Sine)
        .expect("stable with the sine form");
    let mut error = m.error().clone();
    error.amplitudes_m.truncate(4);
    error.phases_rad.truncate(4);
    m.with_error(error).expect("4 harmonics")
}

fn rk4_steps(c: &mut Criterion) {
    let op = OperatingPoint::constant(2304.0, 76.5).expect("op");
    let mut g = c.benchmark_group("rk4");
    g.throughput(Throughput::Elements(STEPS as u64));
    g.sample_size(20);
    for (name, m) in [
        ("4-state, rectangular k, 8 harmonics", model()),
        (
            "4-state, sine k, 4 harmonics (peer config)",
            reference_like(),
        ),
    ] {
        let sys = PairSystem::new(&m, &op);
        let y0 = simulate::equilibrium_state(&m, &op, &sys);
        g.bench_function(name, |b| {
            b.iter(|| {
                integrate::integrate(
                    m.integrator(),
                    &sys,
                    0.0,
                    black_box(y0),
                    m.step_s(),
                    STEPS,
                    |_, _, _, _| true,
                )
            })
        });
    }
    let m = model();
    let sys = ReducedSystem::new(&m, &op);
    let y0 = simulate::equilibrium_reduced(&m, &sys);
    g.bench_function("reduced 2-state", |b| {
        b.iter(|| {
            integrate::integrate(
                m.integrator(),
                &sys,
                0.0,
                black_box(y0),
                m.step_s(),
                STEPS,
                |_, _, _, _| true,
            )
        })
    });
    g.finish();
}

fn paper_run(c: &mut Criterion) {
    let m = model();
    let dir = tempfile::tempdir().expect("tempdir");
    let mut g = c.benchmark_group("paper");
    g.sample_size(10);
    g.bench_function("full paper run (13 cases, 2 s each, figures)", |b| {
        b.iter(|| {
            axlediag::paper::run(&m, &axlediag::paper::PaperOptions::default(), dir.path())
                .expect("paper run")
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    // No HTML plots: criterion's plotter would look for system fonts, which this crate never uses.
    config = Criterion::default().without_plots();
    targets = rk4_steps, paper_run
}
criterion_main!(benches);
