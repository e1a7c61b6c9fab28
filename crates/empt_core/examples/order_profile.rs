//! The order resampler alone (the detection pipeline's 12-point Lagrange pass) on 2^20 samples
//! at 50 kHz with a 2 % speed drift, for profilers: `cargo run --release -p empt_core --example
//! order_profile -- REPEATS` (`RAYON_NUM_THREADS=1` for one core). Prints the time per pass and
//! the sum of the resampled values (two builds that resample alike print the same sum).
use empt_core::signal::order::OrderResampler;
fn main() {
    let fs = 50_000.0;
    let n = 1 << 20;
    let tau = std::f64::consts::TAU;
    let theta: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            tau * (10.0 * t + 0.02 * 10.0 / (tau * 0.5) * (tau * 0.5 * t).sin())
        })
        .collect();
    let x: Vec<f64> = theta.iter().map(|a| -3.5 + 0.2 * (21.0 * a).cos()).collect();
    let r = OrderResampler::new();
    let grid = r.plan_grid(&theta, fs, None, None).unwrap();
    let mut y = vec![0.0; grid.len()];
    let reps: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(1);
    let mut r = r;
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        r.resample_into(&x, &theta, fs, &grid, &mut y).unwrap();
    }
    eprintln!("{:.2} ms per pass, sum {:?}", t0.elapsed().as_secs_f64() * 1e3 / reps as f64, y.iter().sum::<f64>());
}
