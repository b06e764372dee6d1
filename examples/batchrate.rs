//! Prints the batched RK4 step rate (four draws in four lanes, one core): `cargo run --release --example batchrate`.
use axlediag::model::batch;
use axlediag::{GearModel, OperatingPoint};

fn main() {
    let base = GearModel::load(std::path::Path::new("models/hypoid-9x43.toml")).expect("model");
    let models: [GearModel; batch::LANES] = std::array::from_fn(|d| {
        base.with_backlash_m([0.01, 0.05, 0.1, 0.3][d] * 1e-3)
            .expect("backlash")
    });
    let op = OperatingPoint::constant(2304.0, 76.5).expect("op");
    let n = 5_000_000;
    let t = std::time::Instant::now();
    let y = batch::integrate_lanes(&models, &op, n).expect("batch");
    let dt = t.elapsed().as_secs_f64();
    println!(
        "{} lanes × {n} steps in {dt:.3} s wall: {:.2} M steps/s summed over lanes (final θp {:.3})",
        batch::LANES,
        (batch::LANES * n) as f64 / dt / 1e6,
        y[0][0]
    );
}
