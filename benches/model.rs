//! Speed of the gear model: RK4 steps per second of the 4-state Eq. 4 (no observer work), the
//! reduced form, four draws one after another against the same four in the batched integrator's
//! SIMD lanes, and a whole `paper` run (13 cases, descriptors, Lyapunov exponents, figures).
//!
//! Run: `cargo bench --bench model`. Peer: tools/peer_rk4.py (numpy loop, numba, scipy solve_ivp).

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use axlediag::{GearModel, OperatingPoint};
use std::hint::black_box;

use axlediag::model::{batch, integrate};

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

/// Four draws of `base` as a signature library draws them: backlash, k0 and ζ apart.
fn four_draws(base: GearModel) -> [GearModel; batch::LANES] {
    std::array::from_fn(|d| {
        let m = base
            .with_backlash_m([0.01, 0.05, 0.1, 0.3][d] * 1e-3)
            .expect("backlash in range");
        let mut stiffness = *m.stiffness();
        stiffness.k0_n_per_m *= 0.85 + 0.1 * d as f64;
        let mut damping = *m.damping();
        damping.zeta = 0.03 + 0.01 * d as f64;
        m.with_dynamics(stiffness, damping, *m.shaft_terms(), m.step_s())
            .expect("stable draw")
    })
}

fn rk4_batch(c: &mut Criterion) {
    let op = OperatingPoint::constant(2304.0, 76.5).expect("op");
    let models = four_draws(model());
    let mut g = c.benchmark_group("rk4-batch");
    // Steps summed over the four draws.
    g.throughput(Throughput::Elements((batch::LANES * STEPS) as u64));
    g.sample_size(20);
    let systems = models.clone().map(|m| {
        let sys = PairSystem::new(&m, &op);
        let y0 = simulate::equilibrium_state(&m, &op, &sys);
        (m, sys, y0)
    });
    g.bench_function("scalar, 4 draws one after another", |b| {
        b.iter(|| {
            systems.each_ref().map(|(m, sys, y0)| {
                integrate::integrate(
                    m.integrator(),
                    sys,
                    0.0,
                    black_box(*y0),
                    m.step_s(),
                    STEPS,
                    |_, _, _, _| true,
                )
            })
        })
    });
    g.bench_function("batched, 4 draws in 4 lanes", |b| {
        b.iter(|| batch::integrate_lanes(black_box(&models), &op, STEPS).expect("batch"))
    });
    let peer_like = four_draws(reference_like());
    g.bench_function(
        "batched, 4 draws in 4 lanes, sine k, 4 harmonics (peer config)",
        |b| b.iter(|| batch::integrate_lanes(black_box(&peer_like), &op, STEPS).expect("batch")),
    );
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
    targets = rk4_steps, rk4_batch, paper_run
}
criterion_main!(benches);
