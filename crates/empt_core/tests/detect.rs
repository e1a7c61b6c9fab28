//! Issue 13 "Detection you can trust": each test against an independent value (closed forms
//! evaluated directly on the grid, binomial sums, sampling distributions).

use empt_core::error::{EmptError, SignalError};
use empt_core::signal::order::synchronous_average;
use empt_core::signal::residual::LineKind;
use empt_core::signal::stats::f_sf;
use empt_core::signal::{Band, Current, Line, ResidualConfig, ResonanceResidual};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use std::f64::consts::PI;

const TAU: f64 = 2.0 * PI;

/// Constant-speed angle: `speed` rev/s, `n` samples at `fs`.
fn ramp(speed: f64, fs: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| TAU * speed * i as f64 / fs).collect()
}

/// `sum a cos(o theta + phi)` on `theta`.
fn tones(theta: &[f64], dc: f64, lines: &[(f64, f64, f64)]) -> Vec<f64> {
    theta.iter().map(|&t| dc + lines.iter().map(|&(o, a, ph)| a * (o * t + ph).cos()).sum::<f64>()).collect()
}

/// Peak-to-peak of `f(theta) = sum a cos(o theta + phi)` over `theta` in `[0, 2 pi r)`, as a
/// function (the pipeline's FI is the residual's crest-to-trough, not its samples'): a scan at
/// 256 points per period of the highest order, then Newton on `f' = 0` from every scanned
/// local extreme within 1e-3 of the sum of amplitudes of the largest. (`_p`, the pipeline's
/// grid, does not enter.)
fn pp_on_grid(lines: &[(f64, f64, f64)], _p: usize, r: usize) -> f64 {
    let o_max = lines.iter().map(|l| l.0).fold(0.0, f64::max);
    let amp: f64 = lines.iter().map(|l| l.1).sum();
    let n = (256.0 * o_max * r as f64).ceil() as usize;
    let h = TAU * r as f64 / n as f64;
    let f = |t: f64, d: u32| -> f64 {
        lines
            .iter()
            .map(|&(o, a, ph)| {
                let x = o * t + ph;
                a * o.powi(d as i32) * [x.cos(), -x.sin(), -x.cos()][d as usize]
            })
            .sum()
    };
    let v: Vec<f64> = (0..n).map(|k| f(h * k as f64, 0)).collect();
    let mut ext = [f64::NEG_INFINITY, f64::NEG_INFINITY];
    for (e, sign) in [(0usize, 1.0), (1, -1.0)] {
        let top = v.iter().map(|x| sign * x).fold(f64::NEG_INFINITY, f64::max);
        for k in 0..n {
            let (a, b, c) = (sign * v[(k + n - 1) % n], sign * v[k], sign * v[(k + 1) % n]);
            if b >= a && b >= c && b >= top - 1e-3 * amp {
                let mut t = h * k as f64;
                for _ in 0..30 {
                    t -= f(t, 1) / f(t, 2);
                }
                ext[e] = ext[e].max(b).max(sign * f(t, 0));
            }
        }
    }
    ext[0] + ext[1]
}

fn run(cfg: &ResidualConfig, q: &[f64], theta: &[f64]) -> empt_core::signal::ResidualResult {
    let d = vec![0.0; q.len()];
    ResonanceResidual::new(cfg.clone()).unwrap().run(Current::Dq { d: &d, q }, theta).unwrap()
}

// ------------------------------------------------------------- item 1: band edges on bins

/// Lines exactly on the 400 and 500 Hz edge bins (orders 40 and 50 at 10 rev/s) and just
/// outside (39, 51): the band keeps 40..=50 whatever the last bits of fs or of the speed.
#[test]
fn band_edges_on_bins_are_stable() {
    let fs = 20_000.0;
    let r = 20;
    let n = r * 2000 + 1;
    let mesh = [(21.0, 0.2, 0.0), (42.0, 0.05, 0.4), (63.0, 0.03, -1.0)];
    let inband = [(40.0, 0.003, 0.3), (45.0, 0.004, 0.0), (50.0, 0.002, 1.1)];
    let outside = [(39.0, 0.01, 0.0), (51.0, 0.01, 0.5)];
    let all: Vec<_> = mesh.iter().chain(&inband).chain(&outside).copied().collect();
    let sum = 0.2 + 0.05 + 0.03;
    let mut fis = Vec::new();
    for (fs_used, speed) in [
        (fs, 10.0),
        (fs * (1.0 + 1e-9), 10.0),
        (fs * (1.0 - 1e-9), 10.0),
        (fs * (1.0 + 1e-13), 10.0),
        (fs * (1.0 - 5e-11), 10.0),
        (fs, 10.0 * (1.0 + 1e-9)),
        (fs, 10.0 * (1.0 - 1e-9)),
    ] {
        let theta = ramp(speed, fs, n);
        let q = tones(&theta, -3.5, &all);
        let cfg = ResidualConfig::new(fs_used, Line::Order(21.0));
        let res = run(&cfg, &q, &theta);
        assert_eq!(res.params.n_revs, r);
        assert_eq!(res.params.band_bins, (800, 1000));
        let p = res.params.samples_per_rev;
        let want = pp_on_grid(&inband, p, r) / sum;
        assert!((res.fi - want).abs() < 1e-6 * want, "fs {fs_used} speed {speed}: FI {} vs {want}", res.fi);
        fis.push(res.fi);
    }
    let f0 = fis[0];
    for f in &fis {
        assert!((f - f0).abs() < 0.01 * f0, "{fis:?}");
    }
}

/// 20 revolutions at 10 rev/s and 40 kHz: mesh lines at orders 21 and 42 (amplitudes summing
/// to 0.25) and lines at orders 40.5-50 whose peaks fall between grid points on every grid; with
/// the closed-form FI of the in-band lines.
fn crest_record() -> (f64, Vec<f64>, Vec<f64>, f64) {
    let fs = 40_000.0;
    let r = 20;
    let theta = ramp(10.0, fs, r * 4000 + 1);
    let mesh = [(21.0, 0.2, 0.0), (42.0, 0.05, 0.4)];
    let inband = [(40.5, 0.003, 0.3), (44.0, 0.004, 0.1), (49.75, 0.002, 1.1)];
    let all: Vec<_> = mesh.iter().chain(&inband).copied().collect();
    let q = tones(&theta, -3.5, &all);
    let want = pp_on_grid(&inband, 0, r) / 0.25;
    (fs, theta, q, want)
}

/// FI is the residual's crest-to-trough as a function of angle, so it does not depend on the
/// grid it is computed on: lines at orders 40.5-50 (peaks between grid points on every grid)
/// give the closed-form value on grids of 140 to 8192 samples per revolution, where the
/// samples alone fall short by up to 6.4 %; a grid whose anti-alias taper would reach the
/// denominator's mesh harmonics is refused, naming them.
#[test]
fn fi_does_not_depend_on_the_grid() {
    let (fs, theta, q, want) = crest_record();
    let mut short_by: f64 = 0.0;
    for p in [140, 160, 256, 333, 512, 1000, 4096, 8192] {
        let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
        cfg.n_mesh_harmonics = 2;
        cfg.samples_per_rev = Some(p);
        let res = run(&cfg, &q, &theta);
        assert_eq!(res.params.samples_per_rev, p);
        assert!((res.fi - want).abs() < 1e-6 * want, "p {p}: FI {} vs {want}", res.fi);
        // what the samples alone give
        let (mn, mx) = res.residual.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        short_by = short_by.max(1.0 - (mx - mn) / 0.25 / want);
    }
    assert!(short_by > 0.05, "the samples alone are short by {short_by}");
    // the third mesh harmonic (order 63) under the taper of a 160-sample grid (orders < 57.6)
    let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
    cfg.samples_per_rev = Some(160);
    let d = vec![0.0; q.len()];
    let e = ResonanceResidual::new(cfg).unwrap().run(Current::Dq { d: &d, q: &q }, &theta).unwrap_err();
    assert!(
        matches!(e, EmptError::Signal(SignalError::InvalidParameter { ref field, .. }) if field == "n_mesh_harmonics"),
        "{e}"
    );
}

/// Without the full-length residual (`keep_residual = false`, as the Python layer and the sweep
/// run it) the crest-to-trough is read off the residual at every `d`-th grid point (an inverse
/// FFT of length `m / d`): the same closed-form value as above, the same FI as the full
/// residual's to rounding, and `residual_from_band` of the band's bins gives the full residual
/// to the bit.
#[test]
fn fi_without_the_full_residual_is_the_same() {
    use empt_core::signal::residual::residual_from_band;
    let (fs, theta, q, want) = crest_record();
    // grid lengths 2800 (no decimation: fewer than 32 samples per period of order 50), 10240,
    // 81920 (every 2nd point), 163840 (every 5th)
    for p in [140, 512, 4096, 8192] {
        let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
        cfg.n_mesh_harmonics = 2;
        cfg.samples_per_rev = Some(p);
        let full = run(&cfg, &q, &theta);
        cfg.keep_residual = false;
        cfg.map_to_time = false;
        let lean = run(&cfg, &q, &theta);
        assert!(lean.residual.is_empty());
        assert!((lean.fi - want).abs() < 1e-6 * want, "p {p}: FI {} vs {want}", lean.fi);
        assert!((lean.fi - full.fi).abs() < 1e-12 * full.fi, "p {p}: {} vs {}", lean.fi, full.fi);
        assert_eq!(lean.fi_tsa, full.fi_tsa);
        let m = full.params.n_revs * full.params.samples_per_rev;
        let rebuilt = residual_from_band(&lean.band_spectrum, lean.params.band_bins.0, m).unwrap();
        assert_eq!(rebuilt, full.residual, "p {p}");
    }
}

// ------------------------------------------------------------- item 2: whole periods

#[test]
fn window_spans_whole_gearbox_periods() {
    let fs = 20_000.0;
    // 22.5 revolutions: 22 whole revolutions, 5 whole carrier periods of 4 revolutions = 20
    let n = 45_000;
    let theta = ramp(10.0, fs, n);
    // a carrier-order line (order 45.25 = 181/4) sits on a bin only over whole carrier periods
    let lines = [(21.0, 0.2, 0.0), (42.0, 0.05, 0.0), (63.0, 0.03, 0.0), (45.25, 0.004, 0.2)];
    let q = tones(&theta, 1.0, &lines);
    let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
    let free = run(&cfg, &q, &theta);
    assert_eq!(free.params.n_revs, 22);
    cfg.period_revs = Some(4.0);
    let res = run(&cfg, &q, &theta);
    assert_eq!(res.params.n_revs, 20);
    assert_eq!(res.params.n_periods, 5);
    assert_eq!(res.params.period_revs, Some(4.0));
    let k = (45.25 * 20.0) as usize;
    assert!((res.amplitude[k] - 0.004).abs() < 1e-9, "{}", res.amplitude[k]);
    // over 22 revolutions the line falls half-way between bins 995 and 996: it leaks
    assert!(free.amplitude[995] < 0.0031 && free.amplitude[996] < 0.0031);
    // FI: PP of the line on the grid over the sum (one on-bin tone)
    let want = pp_on_grid(&[(45.25, 0.004, 0.2)], res.params.samples_per_rev, 20) / 0.28;
    assert!((res.fi - want).abs() < 1e-7 * want);
    // n_revs must be a multiple of the period
    cfg.n_revs = Some(10);
    let e = ResonanceResidual::new(cfg.clone()).unwrap().run(Current::Dq { d: &q, q: &q }, &theta).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::InvalidParameter { ref field, .. }) if field == "n_revs"));
    cfg.n_revs = Some(8);
    assert_eq!(run(&cfg, &q, &theta).params.n_periods, 2);
    // a period of 2.5 revolutions: whole revolutions need an even number of periods: 8 x 2.5 = 20
    cfg.n_revs = None;
    cfg.period_revs = Some(2.5);
    let r = run(&cfg, &q, &theta);
    assert_eq!((r.params.n_revs, r.params.n_periods), (20, 8));
    // a record shorter than one period
    cfg.period_revs = Some(30.0);
    let e = ResonanceResidual::new(cfg).unwrap().run(Current::Dq { d: &q, q: &q }, &theta).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::InvalidParameter { ref field, .. }) if field == "period_revs"));
}

// ------------------------------------------------------------- item 3: coincidences

#[test]
fn coincidences_are_listed_and_leave_the_denominator() {
    let fs = 20_000.0;
    let r = 20;
    let theta = ramp(10.0, fs, r * 2000 + 1);
    // mesh 21 (pp = 2): mesh 2 (order 42) = machine h = 21; sideband 21 + 3 = machine h = 12
    let lines = [(21.0, 0.2, 0.0), (42.0, 0.05, 0.0), (63.0, 0.03, 0.0), (45.0, 0.004, 0.0), (46.0, 0.01, 0.0)];
    let q = tones(&theta, -3.5, &lines);
    let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
    cfg.fault = Some(Line::Order(1.0));
    cfg.machine_harmonics = vec![21.0, 12.0, 23.0];
    let res = run(&cfg, &q, &theta);
    let got: Vec<(usize, Vec<String>)> =
        res.coincidences.iter().map(|c| (c.bin, c.lines.iter().map(LineKind::label).collect())).collect();
    assert_eq!(
        got,
        vec![
            (480, vec!["machine:12".to_string(), "sideband:1:+3".to_string()]),
            (840, vec!["mesh:2".to_string(), "machine:21".to_string()]),
        ]
    );
    assert!((res.coincidences[1].order - 42.0).abs() < 1e-12);
    assert_eq!(res.mesh_harmonics_used, vec![1, 3]);
    // the residual is the order-45 line alone (46 = machine h = 23 is zeroed)
    let want = pp_on_grid(&[(45.0, 0.004, 0.0)], res.params.samples_per_rev, r) / (0.2 + 0.03);
    assert!((res.fi - want).abs() < 1e-7 * want, "{} vs {want}", res.fi);
    assert_eq!(res.mesh_amplitudes.len(), 3);
}

// ------------------------------------------------------------- item 5: TSA

#[test]
fn synchronous_average_of_noise_and_of_a_periodic_tone() {
    let mut rng = Pcg64::seed_from_u64(5);
    let normal = Normal::new(0.0, 1.0).unwrap();
    let (n_per, len) = (16usize, 8192usize);
    let y: Vec<f64> = (0..n_per * len).map(|_| normal.sample(&mut rng)).collect();
    let a = synchronous_average(&y, len).unwrap();
    let mean = a.iter().sum::<f64>() / len as f64;
    let sd = (a.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (len - 1) as f64).sqrt();
    // sd of the average = 1/sqrt(16) = 0.25; the estimate's relative sd is 1/sqrt(2 len) = 0.8 %
    assert!((sd - 0.25).abs() < 4.0 * 0.25 / (2.0 * len as f64).sqrt(), "sd {sd}");
    // a tone periodic in `len` is unchanged
    let t: Vec<f64> = (0..n_per * len).map(|i| (TAU * 7.0 * i as f64 / len as f64 + 0.3).sin()).collect();
    let at = synchronous_average(&t, len).unwrap();
    assert!(at.iter().zip(&t).all(|(a, b)| (a - b).abs() < 1e-12));
    assert!(synchronous_average(&t, 1000).is_err());
}

#[test]
fn fi_tsa_keeps_periodic_lines_and_drops_others() {
    let fs = 20_000.0;
    let theta = ramp(10.0, fs, 40_001);
    let mesh = [(21.0, 0.2, 0.0), (42.0, 0.05, 0.4), (63.0, 0.03, -1.0)];
    let per_rev = (45.0, 0.004, 0.3);
    let carrier = (46.25, 0.002, 0.0); // repeats every 4 revolutions
    let lines: Vec<_> = mesh.iter().copied().chain([per_rev, carrier]).collect();
    let q = tones(&theta, -3.5, &lines);
    let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
    let res = run(&cfg, &q, &theta);
    let p = res.params.samples_per_rev;
    // default TSA period one revolution: the carrier line averages out
    assert_eq!(res.params.n_periods, 20);
    let want = pp_on_grid(&[per_rev], p, 1) / 0.28;
    assert!((res.fi_tsa - want).abs() < 1e-7 * want, "{} vs {want}", res.fi_tsa);
    assert!((res.fi - pp_on_grid(&[per_rev, carrier], p, 20) / 0.28).abs() < 1e-7 * res.fi);
    // over carrier periods both lines stay: fi_tsa = fi
    cfg.period_revs = Some(4.0);
    let res = run(&cfg, &q, &theta);
    assert_eq!(res.params.n_periods, 5);
    assert!((res.fi_tsa - res.fi).abs() < 1e-9 * res.fi);
    assert_eq!(res.residual_tsa.len(), 4 * p);

    // white noise: the band-passed residual of the average over 20 periods has 1/sqrt(20) of
    // the rms (a wide band, 100..900 Hz, so that the average's ~77 bins give the rms to ~6 %)
    let mut rng = Pcg64::seed_from_u64(9);
    let normal = Normal::new(0.0, 0.05).unwrap();
    let qn: Vec<f64> = tones(&theta, -3.5, &mesh).iter().map(|v| v + normal.sample(&mut rng)).collect();
    cfg.period_revs = None;
    cfg.band = Band::Hz { lo: 100.0, hi: 900.0 };
    let res = run(&cfg, &qn, &theta);
    let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    let gain = rms(&res.residual) / rms(&res.residual_tsa);
    assert!((gain / 20f64.sqrt() - 1.0).abs() < 0.25, "gain {gain}");
}

// ------------------------------------------------------------- item 4: comb statistic

/// Grid on the samples (fs 2 kHz, 10 rev/s, 200 samples per revolution), 20 revolutions:
/// the DFT bins of white noise are independent, so `T/L ~ F(2L, 2M)`.
fn comb_cfg() -> ResidualConfig {
    let mut cfg = ResidualConfig::new(2000.0, Line::Order(21.0));
    cfg.samples_per_rev = Some(200);
    cfg.fault = Some(Line::Order(2.5));
    cfg.n_sidebands = 0;
    cfg.n_mesh_harmonics = 1;
    cfg
}

#[test]
fn comb_p_values_are_uniform_under_white_noise() {
    let theta = ramp(10.0, 2000.0, 4001);
    let cfg = comb_cfg();
    let mut pipe = ResonanceResidual::new(cfg).unwrap();
    let normal = Normal::new(0.0, 1.0).unwrap();
    let seeds = 400;
    let (mut below05, mut below50) = (0, 0);
    let mut lines = 0;
    for seed in 0..seeds {
        let mut rng = Pcg64::seed_from_u64(1000 + seed);
        let q: Vec<f64> = theta.iter().map(|t| 0.3 * (21.0 * t).cos() + normal.sample(&mut rng)).collect();
        let d = vec![0.0; q.len()];
        let r = pipe.run(Current::Dq { d: &d, q: &q }, &theta).unwrap();
        let p = r.comb_p_value.unwrap();
        lines = r.comb_lines;
        below05 += usize::from(p < 0.05);
        below50 += usize::from(p < 0.5);
    }
    assert_eq!(lines, 5);
    // binomial(400, 0.05): mean 20, sd 4.36; binomial(400, 0.5): mean 200, sd 10; 4 sd bounds
    assert!((3..=37).contains(&below05), "{below05} of {seeds} below 0.05");
    assert!((160..=240).contains(&below50), "{below50} of {seeds} below 0.5");
}

#[test]
fn comb_statistic_of_known_tones_matches_closed_form() {
    let theta = ramp(10.0, 2000.0, 4001);
    let cfg = comb_cfg();
    let r_revs = 20usize;
    // band 400..500 Hz -> bins 800..=1000; mesh 42 -> bin 840 (+-1 excluded); comb orders
    // 40, 42.5, 45, 47.5, 50 -> bins 800, 850, 900, 950, 1000; noise: the rest minus +-1 of
    // the comb bins.
    let comb_bins = [800usize, 850, 900, 950, 1000];
    let noise: Vec<usize> =
        (800usize..=1000).filter(|&k| k.abs_diff(840) > 1 && comb_bins.iter().all(|&c| c.abs_diff(k) > 1)).collect();
    assert_eq!(noise.len(), 185);
    // every noise bin a tone of amplitude b (random phase): sigma^2 is exact, T = sum a_j^2 / b^2
    let b = 1e-3;
    let a = [2e-3, 0.0, 3e-3, 1e-3, 4e-3];
    let mut rng = Pcg64::seed_from_u64(3);
    let uni = rand_distr::Uniform::new(0.0, TAU).unwrap();
    let mut lines: Vec<(f64, f64, f64)> =
        noise.iter().map(|&k| (k as f64 / r_revs as f64, b, uni.sample(&mut rng))).collect();
    for (k, aj) in comb_bins.iter().zip(a) {
        lines.push((*k as f64 / r_revs as f64, aj, uni.sample(&mut rng)));
    }
    lines.push((21.0, 0.3, 0.0));
    lines.push((42.0, 0.1, 0.0));
    let q = tones(&theta, 0.5, &lines);
    let res = run(&cfg, &q, &theta);
    assert_eq!(res.comb_orders, vec![40.0, 42.5, 45.0, 47.5, 50.0]);
    assert_eq!((res.comb_lines, res.comb_noise_bins), (5, 185));
    let t_want: f64 = a.iter().map(|x| (x / b) * (x / b)).sum();
    let t = res.comb_statistic.unwrap();
    assert!((t - t_want).abs() < 1e-8 * t_want, "T {t} vs {t_want}");
    // p = I_{M/(M+T)}(M, L) by the binomial sum for integer M, L
    let (l, m) = (5u32, 185u32);
    let x = f64::from(m) / (f64::from(m) + t);
    let nn = l + m - 1;
    let lnf = |k: u32| (1..=k).map(|i| f64::from(i).ln()).sum::<f64>();
    let p_want: f64 = (m..=nn)
        .map(|j| (lnf(nn) - lnf(j) - lnf(nn - j) + f64::from(j) * x.ln() + f64::from(nn - j) * (1.0 - x).ln()).exp())
        .sum();
    let p = res.comb_p_value.unwrap();
    assert!((p - p_want).abs() < 1e-10 * p_want, "p {p} vs {p_want}");
    assert!((p - f_sf(t / 5.0, 10.0, 370.0)).abs() < 1e-15);

    // a low comb band below the mesh (0..200 Hz = orders 0..20): comb orders 2.5 .. 20
    let mut cfg2 = cfg.clone();
    cfg2.comb_band = Some(Band::Hz { lo: 0.0, hi: 200.0 });
    let res2 = run(&cfg2, &q, &theta);
    assert_eq!(res2.comb_lines, 8);
    assert_eq!(res2.params.comb_band_bins, (0, 400));
}

// ------------------------------------------------------------- item 7: resampler

/// Largest line other than bin `k0`, relative to bin `k0`, in dB.
fn spurious_db(amp: &[f64], k0: usize) -> f64 {
    let worst = amp.iter().enumerate().filter(|&(k, _)| k != k0).fold(0.0_f64, |m, (_, v)| m.max(*v));
    20.0 * (worst / amp[k0]).log10()
}

/// A pure order-48 tone at a constant 10.3 rev/s, fs 20 kHz (default grid 2000 per revolution,
/// off the samples): the order spectrum holds the tone alone to >= 200 dB, from dq and from
/// phase-current input alike; 4-point Lagrange (the previous interpolator) leaves lines at
/// about -100 dB.
#[test]
fn resampled_tone_is_clean() {
    use empt_core::signal::dq_to_abc;
    use empt_core::signal::order::{lagrange_weights, OrderResampler};
    use empt_core::signal::AmplitudeSpectrum;
    let fs = 20_000.0;
    let speed = 10.3;
    let n = 40_000;
    let theta = ramp(speed, fs, n);
    let q: Vec<f64> = theta.iter().map(|t| (48.0 * t + 0.3).cos()).collect();
    let d = vec![0.0; n];
    let mut cfg = ResidualConfig::new(fs, Line::Order(21.0));
    cfg.n_mesh_harmonics = 1;
    let mut pipe = ResonanceResidual::new(cfg).unwrap();
    let r = pipe.run(Current::Dq { d: &d, q: &q }, &theta).unwrap();
    let rr = r.params.n_revs;
    let k0 = 48 * rr;
    assert_eq!(r.params.samples_per_rev, 2000);
    assert!((r.amplitude[k0] - 1.0).abs() < 1e-12);
    let db_dq = spurious_db(&r.amplitude, k0);
    // phase currents at the electrical angle 2 theta, Park at the grid angle
    let th_e: Vec<f64> = theta.iter().map(|t| 2.0 * t).collect();
    let (a, b, c) = dq_to_abc(&d, &q, &th_e).unwrap();
    let ra = pipe.run(Current::Abc { a: &a, b: &b, c: &c }, &theta).unwrap();
    let db_abc = spurious_db(&ra.amplitude, k0);
    let diff = ra.amplitude.iter().zip(&r.amplitude).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    // the previous interpolator, by hand: 4-point Lagrange at the same instants
    let rs = OrderResampler::new();
    let grid = rs.plan_grid(&theta, fs, None, None).unwrap();
    let dth = grid.dtheta();
    let y4: Vec<f64> = (0..grid.len())
        .map(|k| {
            let s = (grid.theta0 + k as f64 * dth) / (TAU * speed / fs);
            let base = (s.floor() as usize).clamp(1, n - 3) - 1;
            let w = lagrange_weights::<4>(s - (base + 1) as f64);
            (0..4).map(|j| w[j] * q[base + j]).sum::<f64>()
        })
        .collect();
    let (_, a4) = AmplitudeSpectrum::new(y4.len()).unwrap().amplitude(&y4, 1.0).unwrap();
    let db4 = spurious_db(&a4, k0);
    println!("spurious lines: dq {db_dq:.1} dB, abc {db_abc:.1} dB, |abc - dq| {diff:.2e}; 4-point {db4:.1} dB");
    assert!(db_dq < -200.0 && db_abc < -200.0, "{db_dq} {db_abc}");
    assert!(diff < 1e-12);
    assert!(db4 > -150.0, "4-point Lagrange unexpectedly clean: {db4}");
}

// ------------------------------------------------------------- item 6: encoder counts

/// Encoder counts at 2.5 counts per sample (5000 per revolution, 10 rev/s, fs 20 kHz) and at
/// 2.048 (4096 per revolution): with `encoder_counts_per_rev` FI is that of the true angle to
/// 1 % whatever the counts' phase (offsets 0 and 1/2 count: every other sample on a count
/// boundary), from dq and phase currents; the raw staircase is not.
#[test]
fn encoder_counts_phase_does_not_decide_fi() {
    use empt_core::signal::dq_to_abc;
    use empt_core::signal::measure::quantize_encoder_inplace;
    let fs = 20_000.0;
    let n = 20 * 2000 + 1;
    let truth = ramp(10.0, fs, n);
    let lines = [(21.0, 0.2, 0.0), (42.0, 0.05, 0.4), (63.0, 0.03, -1.0), (45.0, 0.004, 0.3)];
    let q = tones(&truth, -3.5, &lines);
    let d = vec![-1.0; n];
    let th_e: Vec<f64> = truth.iter().map(|t| 2.0 * t).collect();
    let (a, b, c) = dq_to_abc(&d, &q, &th_e).unwrap();
    let cfg = ResidualConfig::new(fs, Line::Order(21.0));
    let fi_true = ResonanceResidual::new(cfg.clone()).unwrap().run(Current::Dq { d: &d, q: &q }, &truth).unwrap().fi;
    let want = pp_on_grid(&[(45.0, 0.004, 0.3)], 2000, 20) / 0.28;
    assert!((fi_true - want).abs() < 1e-7 * want);
    let mut raw = Vec::new();
    for ppr in [5000u32, 4096] {
        let mut c_enc = cfg.clone();
        c_enc.encoder_counts_per_rev = Some(ppr);
        let mut pipe = ResonanceResidual::new(c_enc).unwrap();
        for off in [0.0, 0.5] {
            let mut enc: Vec<f64> = truth.iter().map(|t| t + off * TAU / f64::from(ppr)).collect();
            quantize_encoder_inplace(&mut enc, ppr).unwrap();
            let rq = pipe.run(Current::Dq { d: &d, q: &q }, &enc).unwrap();
            let ra = pipe.run(Current::Abc { a: &a, b: &b, c: &c }, &enc).unwrap();
            println!("ppr {ppr} offset {off}: FI dq {:.6} abc {:.6} (true angle {fi_true:.6})", rq.fi, ra.fi);
            assert!((rq.fi - fi_true).abs() < 0.01 * fi_true, "ppr {ppr} off {off}: {} vs {fi_true}", rq.fi);
            assert!((ra.fi - fi_true).abs() < 0.01 * fi_true, "ppr {ppr} off {off}: {} vs {fi_true}", ra.fi);
            if ppr == 5000 {
                let r = ResonanceResidual::new(cfg.clone()).unwrap().run(Current::Dq { d: &d, q: &q }, &enc).unwrap();
                raw.push(r.fi);
            }
        }
    }
    println!("raw staircase FI at offsets 0, 1/2: {raw:?}");
    assert!((raw[0] - raw[1]).abs() > 0.01 * fi_true, "{raw:?}");
}
