//! Signal-processing tests, each against an independent value (naive DFT, closed forms,
//! published bearing factors).

use empt_core::error::{EmptError, SignalError};
use empt_core::freq::{bearing_frequencies, planetary_frequencies, planetary_mesh_frequency, spur_mesh_frequency};
use empt_core::signal::measure::{
    add_white_noise_inplace, inject_harmonics_inplace, power, quantize_adc_inplace, quantize_encoder_inplace,
    HarmonicFrame,
};
use empt_core::signal::order::{angle_from_encoder_counts, angle_from_tacho, OrderResampler};
use empt_core::signal::{
    abc_to_dq, dq_to_abc, AmplitudeSpectrum, Band, Component, Current, Line, ResidualConfig, ResonanceResidual,
};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::f64::consts::PI;

const TAU: f64 = 2.0 * PI;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1e-300)
}

// ---------------------------------------------------------------- spectrum

#[test]
fn amplitude_spectrum_matches_naive_dft() {
    let mut rng = Pcg64::seed_from_u64(7);
    for n in [2usize, 7, 16, 45, 128, 250, 331] {
        let x: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut plan = AmplitudeSpectrum::new(n).unwrap();
        let (f, a) = plan.amplitude(&x, 1000.0).unwrap();
        assert_eq!(a.len(), n / 2 + 1);
        for k in 0..a.len() {
            // A_k = c_k |sum_j x_j e^{-2 pi i jk/n}| / n, c = 1 at DC and Nyquist, 2 otherwise
            let (mut re, mut im) = (0.0, 0.0);
            for (j, xj) in x.iter().enumerate() {
                let ph = -TAU * (j * k) as f64 / n as f64;
                re += xj * ph.cos();
                im += xj * ph.sin();
            }
            let c = if k == 0 || (n % 2 == 0 && k == n / 2) { 1.0 } else { 2.0 };
            let want = c * re.hypot(im) / n as f64;
            assert!((a[k] - want).abs() < 1e-12, "n={n} k={k}: {} vs {want}", a[k]);
            assert!((f[k] - 1000.0 * k as f64 / n as f64).abs() < 1e-9);
        }
    }
}

#[test]
fn amplitude_of_tone_is_zero_to_peak() {
    let n = 1000;
    let x: Vec<f64> = (0..n).map(|j| 0.25 + 2.0 * (TAU * 37.0 * j as f64 / n as f64 + 0.3).sin()).collect();
    let (_, a) = AmplitudeSpectrum::new(n).unwrap().amplitude(&x, n as f64).unwrap();
    assert!((a[0] - 0.25).abs() < 1e-12);
    assert!((a[37] - 2.0).abs() < 1e-12);
}

// ---------------------------------------------------------------- Park

#[test]
fn abc_dq_round_trip_and_known_values() {
    let mut rng = Pcg64::seed_from_u64(11);
    let n = 500;
    let th: Vec<f64> = (0..n).map(|_| rng.random_range(-20.0..20.0)).collect();
    let d: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
    let q: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
    let (a, b, c) = dq_to_abc(&d, &q, &th).unwrap();
    let (d2, q2) = abc_to_dq(&a, &b, &c, &th).unwrap();
    for i in 0..n {
        assert!((d[i] - d2[i]).abs() < 1e-12 && (q[i] - q2[i]).abs() < 1e-12);
        // a balanced set sums to zero
        assert!((a[i] + b[i] + c[i]).abs() < 1e-12);
    }
    // i_a = -I sin(th), b, c at th -+ 2pi/3 is pure +q of amplitude I (q leads d)
    let i_amp = 3.0;
    let th0 = 0.7_f64;
    let f = |s: f64| -i_amp * (th0 + s).sin();
    let (d, q) = abc_to_dq(&[f(0.0)], &[f(-TAU / 3.0)], &[f(TAU / 3.0)], &[th0]).unwrap();
    assert!(d[0].abs() < 1e-12 && (q[0] - i_amp).abs() < 1e-12);
}

// ---------------------------------------------------------------- order tracking

/// Run-up (chirp): theta = 2 pi (f0 t + k t^2 / 2) from 8 to 12 rev/s; a signal at shaft order 21
/// must land in one bin of the order spectrum.
#[test]
fn order_resampling_of_runup_gives_one_line() {
    let fs = 20_000.0;
    let (f0, f1, t_total) = (8.0, 12.0, 4.0);
    let k = (f1 - f0) / t_total;
    let n = (fs * t_total) as usize;
    let theta: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            TAU * (f0 * t + 0.5 * k * t * t)
        })
        .collect();
    let x: Vec<f64> = theta.iter().map(|th| (21.0 * th).cos()).collect();
    let mut rs = OrderResampler::new();
    let grid = rs.plan_grid(&theta, fs, None, None).unwrap();
    assert!(close(grid.min_speed_hz, f0, 0.02) && close(grid.max_speed_hz, f1, 0.02));
    assert!(grid.anti_alias_hz.is_none());
    let y = rs.resample(&x, &theta, fs, &grid).unwrap();
    let (_, a) = AmplitudeSpectrum::new(y.len()).unwrap().amplitude(&y, grid.samples_per_rev as f64).unwrap();
    let bin = 21 * grid.n_revs;
    let total: f64 = a.iter().map(|v| v * v).sum();
    assert!(a[bin] * a[bin] / total > 1.0 - 1e-8, "fraction {}", a[bin] * a[bin] / total);
    assert!((a[bin] - 1.0).abs() < 1e-5);

    // the same signal's *time* spectrum smears over the speed range: one bin holds little.
    let (_, at) = AmplitudeSpectrum::new(n).unwrap().amplitude(&x, fs).unwrap();
    let tt: f64 = at.iter().map(|v| v * v).sum();
    let best = at.iter().fold(0.0_f64, |m, v| m.max(v * v));
    assert!(best / tt < 0.05);
}

#[test]
fn coarse_grid_switches_on_anti_alias() {
    // 10 rev/s, fs 20 kHz; grid of 256 samples/rev -> Nyquist 128 orders = 1280 Hz.
    // A 2450 Hz tone (order 245) would alias to order 256-245 = 11 without the low-pass.
    let fs = 20_000.0;
    let n = 40_000;
    let theta: Vec<f64> = (0..n).map(|i| TAU * 10.0 * i as f64 / fs).collect();
    let x: Vec<f64> = theta.iter().map(|th| (245.0 * th).cos() + 0.5 * (30.0 * th).cos()).collect();
    let mut rs = OrderResampler::new();
    let grid = rs.plan_grid(&theta, fs, Some(256), None).unwrap();
    let fc = grid.anti_alias_hz.unwrap();
    assert!(close(fc, 0.45 * 256.0 * 10.0, 1e-6));
    let y = rs.resample(&x, &theta, fs, &grid).unwrap();
    let (_, a) = AmplitudeSpectrum::new(y.len()).unwrap().amplitude(&y, 256.0).unwrap();
    let r = grid.n_revs;
    assert!(a[11 * r] < 1e-6, "aliased line {}", a[11 * r]);
    assert!((a[30 * r] - 0.5).abs() < 1e-4);
}

#[test]
fn a_coarse_grid_keeps_every_order_below_its_pass_band_on_a_runup() {
    // shaft 5 -> 15 Hz over 2 s (20 revolutions), orders 21 and 42 of amplitudes 1.0 and 0.3.
    // A low-pass fixed in Hz at 0.45 p f_min (576 Hz for p = 256) removed order 42 above
    // 13.7 Hz (it came out 0.1994); the filter in orders keeps every order below 0.36 p.
    let fs = 20_000.0;
    let (t_end, f0, f1) = (2.0, 5.0, 15.0);
    let n = (t_end * fs) as usize + 1;
    let theta: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            TAU * (f0 * t + 0.5 * (f1 - f0) / t_end * t * t)
        })
        .collect();
    let x: Vec<f64> = theta.iter().map(|th| (21.0 * th).cos() + 0.3 * (42.0 * th).cos()).collect();
    for p in [64, 128, 256, 1024, 4096] {
        let mut rs = OrderResampler::new();
        let grid = rs.plan_grid(&theta, fs, Some(p), None).unwrap();
        assert_eq!(grid.anti_alias_order.is_some(), (p as f64) < fs / f0, "p = {p}");
        let y = rs.resample(&x, &theta, fs, &grid).unwrap();
        let (_, a) = AmplitudeSpectrum::new(y.len()).unwrap().amplitude(&y, p as f64).unwrap();
        let r = grid.n_revs;
        for (order, amp) in [(21usize, 1.0), (42, 0.3)] {
            if (order as f64) < grid.usable_order(fs) {
                assert!((a[order * r] - amp).abs() < 1e-3, "p = {p}, order {order}: {}", a[order * r]);
            }
        }
        if p >= 128 {
            // 42 < 0.36 p: both lines must be there
            assert!((a[42 * r] - 0.3).abs() < 1e-3, "p = {p}: {}", a[42 * r]);
        }
    }
}

#[test]
fn encoder_counts_and_tacho_reconstruct_the_angle() {
    let fs = 50_000.0;
    let n = 50_000;
    // speed 10 rev/s with a 3 % ripple at 1.3 Hz
    let truth: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            TAU * (10.0 * t + 0.3 / (TAU * 1.3) * (1.0 - (TAU * 1.3 * t).cos()))
        })
        .collect();
    let mut counts = truth.clone();
    quantize_encoder_inplace(&mut counts, 1024).unwrap();
    let res = TAU / 1024.0;
    assert!(counts.iter().zip(&truth).all(|(c, t)| t - c >= -1e-12 && t - c < res + 1e-12));
    let smooth = angle_from_encoder_counts(&counts).unwrap();
    // edge timing good to half a sample: angle error below speed x 0.5/fs plus interpolation
    let bound = TAU * 10.3 * 0.5 / fs + 1e-5;
    let inner = 100..n - 100;
    let err = inner.clone().map(|i| (smooth[i] - truth[i]).abs()).fold(0.0, f64::max);
    assert!(err < bound, "encoder error {err} vs {bound}");

    // tacho: one pulse per rev as a 50 % duty square wave of the true angle
    let tacho: Vec<f64> = truth.iter().map(|t| if t.rem_euclid(TAU) < PI { 1.0 } else { 0.0 }).collect();
    let ang = angle_from_tacho(&tacho, 1, None).unwrap();
    // first rising edge is at truth = 2 pi: the tacho angle is truth - 2 pi, speed-ripple limited
    let err = (10_000..40_000).map(|i| (ang[i] - (truth[i] - TAU)).abs()).fold(0.0, f64::max);
    assert!(err < 0.02, "tacho error {err}");
}

// ---------------------------------------------------------------- pipeline

/// q current at constant speed 10 rev/s, fs = 45 kHz (4500 samples per rev, so the grid falls
/// on the samples): DC + mesh harmonics at orders 21, 42, 63 + a fault line at order 45
/// (450 Hz, in band) + a machine harmonic at order 46 (h = 23 of f_e, pp = 2) + 300 Hz out of
/// band + a low-frequency fault line at order 1 (f_GF) + sidebands at 21 +- 1.
/// Residual = b cos(45 theta): PP = 2b (extremes on the grid since 4500 is a multiple of 90),
/// FI = 2b / (A1 + A2 + A3) (5.18); FI_existing = c / (A1 + A2 + A3).
fn synthetic(n_revs: usize) -> (Vec<f64>, Vec<f64>, f64) {
    let fs = 45_000.0;
    let n = n_revs * 4500 + 1;
    let theta: Vec<f64> = (0..n).map(|i| TAU * 10.0 * i as f64 / fs).collect();
    let q: Vec<f64> = theta
        .iter()
        .map(|&t| {
            -3.5 + 0.2 * (21.0 * t).cos()
                + 0.05 * (42.0 * t + 0.4).cos()
                + 0.03 * (63.0 * t - 1.0).sin()
                + 0.004 * (45.0 * t).cos()
                + 0.02 * (46.0 * t + 0.1).cos()
                + 0.05 * (30.0 * t).cos()
                + 0.007 * (t + 0.2).cos()
                + 0.001 * (20.0 * t).cos()
                + 0.0015 * (22.0 * t).cos()
        })
        .collect();
    (theta, q, fs)
}

#[test]
fn fault_indicator_matches_closed_form() {
    let (theta, q, fs) = synthetic(20);
    let d = vec![-3.9; q.len()];
    let mut cfg = ResidualConfig::new(fs, Line::Hz(210.0));
    cfg.fault = Some(Line::Hz(10.0));
    cfg.machine_harmonics = vec![23.0];
    cfg.zero_width = 0;
    let mut p = ResonanceResidual::new(cfg).unwrap();
    let r = p.run(Current::Dq { d: &d, q: &q }, &theta).unwrap();
    let sum = 0.2 + 0.05 + 0.03;
    assert_eq!(r.params.n_revs, 20);
    // 16 x (smallest 2^a 3^b 5^c >= 4500/16 = 281.25) = 16 x 288: grid off the samples
    assert_eq!(r.params.samples_per_rev, 4608);
    assert!(close(r.params.mean_speed_hz, 10.0, 1e-9));
    for (a, want) in r.mesh_amplitudes.iter().zip([0.2, 0.05, 0.03]) {
        assert!(close(*a, want, 1e-6), "{a} vs {want}");
    }
    // extremes of cos(45 theta) fall between grid points: PP within cos(pi 45/4512) of 2b
    let pp_bound = 2.0 * 0.004 * (1.0 - (PI * 45.0 / 4608.0).cos());
    assert!((r.peak_to_peak - 0.008).abs() < pp_bound + 1e-8, "{}", r.peak_to_peak);
    assert!(close(r.fi_existing.unwrap(), 0.007 / sum, 1e-6));
    let ns = 3;
    // sidebands around mesh 1: j = -1 -> order 20, +1 -> order 22
    assert!(close(r.sidebands[ns - 1], 0.001, 1e-5));
    assert!(close(r.sidebands[ns + 1], 0.0015, 1e-5));
    assert!(close(r.sidebands[ns], 0.2, 1e-6));
    // band centre 450 Hz = the fault line
    assert!(close(r.band_sidebands[ns], 0.004, 1e-5));

    // grid on the samples (p = 4500) puts the extremes on the grid: PP = 2b to rounding
    let mut cfg = p.config().clone();
    cfg.samples_per_rev = Some(4500);
    let mut p2 = ResonanceResidual::new(cfg).unwrap();
    let r2 = p2.run(Current::Dq { d: &d, q: &q }, &theta).unwrap();
    assert!(close(r2.peak_to_peak, 0.008, 1e-9));
    assert!(close(r2.fi, 0.008 / sum, 1e-9));
    // the residual mapped back to time is the same cosine
    for (t, v) in r2.time.iter().zip(&r2.residual_time).step_by(997) {
        assert!((v - 0.004 * (45.0 * TAU * 10.0 * t).cos()).abs() < 1e-9);
    }
}

#[test]
fn pipeline_from_phase_currents_equals_dq_input() {
    let (theta, q, fs) = synthetic(8);
    let d = vec![-3.9; q.len()];
    let theta_e: Vec<f64> = theta.iter().map(|t| 2.0 * t).collect();
    let (a, b, c) = dq_to_abc(&d, &q, &theta_e).unwrap();
    let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
    cfg.samples_per_rev = Some(4500);
    let mut p = ResonanceResidual::new(cfg.clone()).unwrap();
    let r_abc = p.run(Current::Abc { a: &a, b: &b, c: &c }, &theta).unwrap();
    let r_dq = p.run(Current::Dq { d: &d, q: &q }, &theta).unwrap();
    assert!((r_abc.fi - r_dq.fi).abs() < 1e-9 * r_dq.fi);
    // d is constant: its band-passed residual is zero
    cfg.component = Component::D;
    let r_d = ResonanceResidual::new(cfg).unwrap().run(Current::Abc { a: &a, b: &b, c: &c }, &theta).unwrap();
    assert!(r_d.peak_to_peak < 1e-10);
}

#[test]
fn row_major_currents_are_read_as_their_columns() {
    // the (n, 3) / (n, 2) rows are the same record: the same samples give the same bits
    let (theta, q, fs) = synthetic(8);
    let n = q.len();
    let d: Vec<f64> = (0..n).map(|i| -3.9 + 1e-3 * (i as f64 * 1e-2).sin()).collect();
    let theta_e: Vec<f64> = theta.iter().map(|t| 2.0 * t).collect();
    let (a, b, c) = dq_to_abc(&d, &q, &theta_e).unwrap();
    let abc_rows: Vec<f64> = (0..n).flat_map(|i| [a[i], b[i], c[i]]).collect();
    let dq_rows: Vec<f64> = (0..n).flat_map(|i| [d[i], q[i]]).collect();
    for component in [Component::Q, Component::D, Component::Magnitude] {
        let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
        cfg.component = component;
        let mut p = ResonanceResidual::new(cfg).unwrap();
        let cols = p.run(Current::Abc { a: &a, b: &b, c: &c }, &theta).unwrap();
        let rows = p.run(Current::AbcRows(&abc_rows), &theta).unwrap();
        assert_eq!(cols.residual, rows.residual, "{component:?}");
        assert_eq!(cols.fi.to_bits(), rows.fi.to_bits());
        let cols = p.run(Current::Dq { d: &d, q: &q }, &theta).unwrap();
        let rows = p.run(Current::DqRows(&dq_rows), &theta).unwrap();
        assert_eq!(cols.residual, rows.residual, "{component:?}");
    }
    // errors count rows and name the column of a bad value
    let mut p = ResonanceResidual::new(ResidualConfig::new(fs, Line::Order(21.0))).unwrap();
    match p.run(Current::AbcRows(&abc_rows[..3 * (n - 2)]), &theta).unwrap_err() {
        EmptError::Signal(SignalError::WrongLength { expected, found, .. }) => {
            assert_eq!((expected, found), (n, n - 2))
        }
        e => panic!("{e}"),
    }
    let mut bad = abc_rows.clone();
    bad[3 * 17 + 2] = f64::NAN;
    match p.run(Current::AbcRows(&bad), &theta).unwrap_err() {
        EmptError::Signal(SignalError::NonFinite { field, index }) => {
            assert_eq!((field.as_str(), index), ("current[:, 2]", 17))
        }
        e => panic!("{e}"),
    }
}

#[test]
fn centred_band_and_speed_drift() {
    // 2 % sinusoidal speed drift: the line at order 45 stays on its bin after resampling.
    let fs = 40_000.0;
    let n = 200_000;
    let theta: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            TAU * (10.0 * t + 0.2 / (TAU * 0.7) * (TAU * 0.7 * t).sin())
        })
        .collect();
    let q: Vec<f64> = theta.iter().map(|&t| 1.0 + 0.3 * (21.0 * t).cos() + 0.01 * (45.0 * t).cos()).collect();
    let d = vec![0.0; n];
    let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
    cfg.band = Band::Centered { center_hz: 449.0, half_width_hz: 30.0 };
    cfg.n_mesh_harmonics = 1;
    let r = ResonanceResidual::new(cfg).unwrap().run(Current::Dq { d: &d, q: &q }, &theta).unwrap();
    assert!(close(r.mesh_amplitudes[0], 0.3, 1e-5));
    assert!(close(r.peak_to_peak, 0.02, 1e-4), "{}", r.peak_to_peak);
    assert_eq!(r.params.band_hz, (419.0, 479.0));
}

// ---------------------------------------------------------------- typed errors

#[test]
fn bad_inputs_give_typed_errors() {
    let (theta, q, fs) = synthetic(4);
    let d = vec![0.0; q.len()];
    let cfg = ResidualConfig::new(fs, Line::Order(21.0));
    let mut p = ResonanceResidual::new(cfg.clone()).unwrap();
    // wrong length
    let e = p.run(Current::Dq { d: &d[1..], q: &q }, &theta).unwrap_err();
    assert!(
        matches!(e, EmptError::Signal(SignalError::WrongLength { expected, found, .. }) if expected == q.len() && found == q.len() - 1)
    );
    // NaN in the current
    let mut qn = q.clone();
    qn[17] = f64::NAN;
    let e = p.run(Current::Dq { d: &d, q: &qn }, &theta).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::NonFinite { index: 17, .. })));
    // NaN in the angle
    let mut tn = theta.clone();
    tn[5] = f64::NAN;
    let e = p.run(Current::Dq { d: &d, q: &q }, &tn).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::NonFinite { index: 5, .. })));
    // angle going backwards
    let mut tb = theta.clone();
    tb[100] = tb[98];
    let e = p.run(Current::Dq { d: &d, q: &q }, &tb).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::NonMonotonic { index: 100, .. })));
    // band above Nyquist
    let mut c2 = cfg.clone();
    c2.band = Band::Hz { lo: 20_000.0, hi: 30_000.0 };
    let e = ResonanceResidual::new(c2).unwrap().run(Current::Dq { d: &d, q: &q }, &theta).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::InvalidParameter { ref field, .. }) if field == "band_hz"));
    // inverted band, no mesh
    let mut c3 = cfg.clone();
    c3.band = Band::Hz { lo: 500.0, hi: 400.0 };
    assert!(ResonanceResidual::new(c3).is_err());
    let c4 = ResidualConfig::new(fs, Line::Hz(-1.0));
    assert!(matches!(ResonanceResidual::new(c4), Err(EmptError::Signal(SignalError::InvalidParameter { .. }))));
    // less than a revolution
    let e = p.run(Current::Dq { d: &d[..1000], q: &q[..1000] }, &theta[..1000]).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::InvalidParameter { .. })));
}

// ---------------------------------------------------------------- frequencies

#[test]
fn planetary_frequencies_of_the_testbed() {
    // Table 5.4: 600 rpm -> f_GM 210 Hz, f_GF 10 Hz; 1500 rpm -> 525, 25 Hz.
    for (rpm, gm, gf) in [(600.0, 210.0, 10.0), (1500.0, 525.0, 25.0)] {
        let f = planetary_frequencies(28, 28, 84, 4, rpm / 60.0).unwrap();
        assert!(close(f.mesh_hz, gm, 1e-12) && close(f.annulus_fault_hz, gf, 1e-12));
        assert!(close(planetary_mesh_frequency(28, 84, rpm / 60.0).unwrap(), gm, 1e-12));
        // mesh = N_s (f_s - f_c): the sun sees the same mesh rate
        assert!(close(f.mesh_hz, 28.0 * (f.sun_hz - f.carrier_hz), 1e-12));
        assert!(close(f.sun_fault_hz, 4.0 * (rpm / 60.0) * 0.75, 1e-12));
        assert!(close(f.planet_fault_hz, gm / 28.0, 1e-12));
    }
    assert!(close(spur_mesh_frequency(25, 800.0 / 60.0).unwrap(), 333.333_333_333, 1e-9));
    assert!(planetary_frequencies(0, 28, 84, 4, 10.0).is_err());
}

#[test]
fn bearing_frequencies_match_published_factors() {
    // CWRU drive-end SKF 6205: 9 balls, d = 0.3126 in, D = 1.537 in; published multiples of
    // shaft speed: BPFI 5.4152, BPFO 3.5848, FTF 0.39828, ball spin (two-race) 4.7135.
    let f = bearing_frequencies(9, 0.3126, 1.537, 0.0, 1.0).unwrap();
    assert!(close(f.bpfi_hz, 5.4152, 2e-4), "{}", f.bpfi_hz);
    assert!(close(f.bpfo_hz, 3.5848, 2e-4), "{}", f.bpfo_hz);
    assert!(close(f.ftf_hz, 0.39828, 2e-4), "{}", f.ftf_hz);
    assert!(close(2.0 * f.bsf_hz, 4.7135, 2e-4), "{}", f.bsf_hz);
    assert!(bearing_frequencies(9, 2.0, 1.0, 0.0, 1.0).is_err());
}

// ---------------------------------------------------------------- realism helpers

#[test]
fn noise_quantisation_and_harmonics() {
    let n = 400_000;
    let x: Vec<f64> = (0..n).map(|i| 2.0 * (i as f64 * 0.01).sin()).collect();
    let mut y = x.clone();
    add_white_noise_inplace(&mut y, 20.0, 42, 0).unwrap();
    let noise: Vec<f64> = y.iter().zip(&x).map(|(a, b)| a - b).collect();
    let snr = 10.0 * (power(&x) / power(&noise)).log10();
    assert!((snr - 20.0).abs() < 0.03, "snr {snr}");
    let mut y2 = x.clone();
    add_white_noise_inplace(&mut y2, 20.0, 42, 0).unwrap();
    assert_eq!(y, y2);
    let mut y3 = x.clone();
    add_white_noise_inplace(&mut y3, 20.0, 42, 1).unwrap();
    assert_ne!(y, y3);

    let mut z = vec![0.1, -0.1, 0.26, 5.0, -5.0];
    quantize_adc_inplace(&mut z, 3, 1.0).unwrap(); // step 0.25
    assert_eq!(z, vec![0.0, 0.0, 0.25, 0.75, -1.0]);

    // a dq-frame harmonic h reads as amplitude A at h f_e in the q spectrum
    let m = 3000;
    let th: Vec<f64> = (0..m).map(|i| TAU * 10.0 * i as f64 / m as f64).collect();
    let (mut a, mut b, mut c) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    inject_harmonics_inplace(&mut a, &mut b, &mut c, &th, &[6.0], &[0.05], &[0.0], HarmonicFrame::Dq).unwrap();
    let (_, q) = abc_to_dq(&a, &b, &c, &th).unwrap();
    let (_, aq) = AmplitudeSpectrum::new(m).unwrap().amplitude(&q, m as f64).unwrap();
    assert!((aq[60] - 0.05).abs() < 1e-12);
    let (mut a, mut b, mut c) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    inject_harmonics_inplace(&mut a, &mut b, &mut c, &th, &[5.0], &[0.05], &[0.0], HarmonicFrame::Abc).unwrap();
    let (_, aa) = AmplitudeSpectrum::new(m).unwrap().amplitude(&a, m as f64).unwrap();
    assert!((aa[50] - 0.05).abs() < 1e-12);
}
