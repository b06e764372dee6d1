//! Prints the RK4 step rate of the 4-state model (one core): `cargo run --release --example steprate`.
use axlediag::model::integrate;
use axlediag::model::simulate::{self, PairSystem};
use axlediag::{GearModel, OperatingPoint};

fn main() {
    let m = GearModel::load(std::path::Path::new("models/hypoid-9x43.toml")).expect("model");
    let op = OperatingPoint::constant(2304.0, 76.5).expect("op");
    let sys = PairSystem::new(&m, &op);
    let y0 = simulate::equilibrium_state(&m, &op, &sys);
    let n = 20_000_000;
    let t = std::time::Instant::now();
    let y = integrate::integrate(
        m.integrator(),
        &sys,
        0.0,
        y0,
        m.step_s(),
        n,
        |_, _, _, _| true,
    );
    let dt = t.elapsed().as_secs_f64();
    println!(
        "{n} steps in {dt:.3} s wall: {:.2} M steps/s (final θp {:.3})",
        n as f64 / dt / 1e6,
        y[0]
    );
}
