//! Criterion benches of the fault-detection pipeline on 2^20 samples: the whole run and its
//! stages (Park, order resampling, one forward real FFT of the same length) side by side.
use criterion::{criterion_group, criterion_main, Criterion};
use empt_core::signal::order::OrderResampler;
use empt_core::signal::{abc_to_dq, dq_to_abc, AmplitudeSpectrum, Current, Line, ResidualConfig, ResonanceResidual};
use std::f64::consts::PI;
use std::hint::black_box;

fn record(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, f64) {
    let fs = 50_000.0;
    let theta: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            2.0 * PI * (10.0 * t + 0.2 / (2.0 * PI * 0.5) * (2.0 * PI * 0.5 * t).sin())
        })
        .collect();
    let q: Vec<f64> = theta.iter().map(|t| -3.5 + 0.2 * (21.0 * t).cos() + 0.003 * (45.0 * t).cos()).collect();
    let d = vec![-3.9; n];
    let th_e: Vec<f64> = theta.iter().map(|t| 2.0 * t).collect();
    let (a, b, c) = dq_to_abc(&d, &q, &th_e).unwrap();
    (a, b, c, theta, fs)
}

fn benches(cr: &mut Criterion) {
    let n = 1 << 20;
    let (a, b, c, theta, fs) = record(n);
    let mut g = cr.benchmark_group("signal_2p20");
    g.sample_size(10);
    let mut cfg = ResidualConfig::new(fs, Line::Hz(210.0));
    cfg.fault = Some(Line::Hz(10.0));
    cfg.machine_harmonics = vec![1.0, 2.0, 3.0, 4.0, 6.0, 12.0, 14.0, 16.0, 18.0, 21.0, 24.0];
    let mut pipe = ResonanceResidual::new(cfg).unwrap();
    pipe.run(Current::Abc { a: &a, b: &b, c: &c }, &theta).unwrap();
    g.bench_function("pipeline_abc", |bn| {
        bn.iter(|| black_box(pipe.run(Current::Abc { a: &a, b: &b, c: &c }, &theta).unwrap().fi))
    });
    let th_e: Vec<f64> = theta.iter().map(|t| 2.0 * t).collect();
    g.bench_function("park", |bn| bn.iter(|| black_box(abc_to_dq(&a, &b, &c, &th_e).unwrap())));
    let mut rs = OrderResampler::new();
    let grid = rs.plan_grid(&theta, fs, None, None).unwrap();
    let mut y = vec![0.0; grid.len()];
    g.bench_function("resample", |bn| bn.iter(|| rs.resample_into(&a, &theta, fs, &grid, &mut y).unwrap()));
    let mut plan = AmplitudeSpectrum::new(n).unwrap();
    let mut out = vec![0.0; n / 2 + 1];
    g.bench_function("rfft_amplitude_2p20", |bn| bn.iter(|| plan.amplitude_inplace(&a, &mut out).unwrap()));
    let m = grid.len();
    let mut plan_m = AmplitudeSpectrum::new(m).unwrap();
    let mut out_m = vec![0.0; m / 2 + 1];
    g.bench_function("rfft_amplitude_grid_len", |bn| bn.iter(|| plan_m.amplitude_inplace(&y, &mut out_m).unwrap()));
    g.finish();
}

criterion_group!(signal, benches);
criterion_main!(signal);
