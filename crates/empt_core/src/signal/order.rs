//! Computed order tracking: resampling from time to a uniform grid in shaft angle.
//!
//! The grid starts at the first angle sample and spans an *integer* number of revolutions `R`,
//! with `p` samples per revolution (`M = R p` samples). Every shaft order that is a multiple of
//! `1/R` (in particular every integer order: mesh lines of a gear on that shaft, the harmonics of
//! the electrical frequency `f_e = pole_pairs x f_shaft`) then falls exactly on an FFT bin, free
//! of leakage, whatever the speed profile.
//!
//! The default `p = ceil(fs / f_min)` (rounded up to a multiple of 16, `f_min` the slowest
//! quarter-revolution speed in the record) makes the angle grid at least as dense as the time
//! grid everywhere, so resampling cannot alias. A coarser user-chosen `p` switches on an
//! anti-alias low-pass (zero-phase, applied in time before resampling) at
//! `0.45 p f_min` Hz, 90 % of the grid's Nyquist at the slowest speed.
//! Values between samples come from [`INTERP_POINTS`]-point Lagrange interpolation in time, at
//! the instants where the angle, linearly interpolated between its samples, crosses the grid.

use crate::error::SignalError;
use crate::signal::{check_finite, check_positive, invalid};
use realfft::num_complex::Complex64;
use realfft::RealFftPlanner;
use std::f64::consts::PI;

const TWO_PI: f64 = 2.0 * PI;

/// Check that `angle` is finite and never decreases.
///
/// # Errors
/// `NonFinite`, `NonMonotonic` (index of the first sample below its predecessor).
pub fn check_nondecreasing(field: &str, angle: &[f64]) -> Result<(), SignalError> {
    check_finite(field, angle)?;
    match angle.windows(2).position(|w| w[1] < w[0]) {
        Some(i) => Err(SignalError::NonMonotonic { field: field.to_string(), index: i + 1 }),
        None => Ok(()),
    }
}

/// `(finite and never decreasing, strictly increasing)` of `a`, in one branch-free pass over
/// blocks (vectorised).
fn monotone_flags(a: &[f64]) -> (bool, bool) {
    let Some(&first) = a.first() else { return (true, true) };
    let (mut valid, mut strict) = (first.is_finite(), true);
    const BLOCK: usize = 1024;
    let block = |(p, q): (&[f64], &[f64])| {
        p.iter().zip(q).fold((true, true), |(v, s), (x0, x1)| (v & (x1 >= x0) & x1.is_finite(), s & (x1 > x0)))
    };
    let (head, tail) = (&a[..a.len() - 1], &a[1..]);
    if a.len() >= 1 << 16 {
        // a long record on every core
        use rayon::prelude::*;
        let (v, s) = head
            .par_chunks(BLOCK)
            .zip(tail.par_chunks(BLOCK))
            .map(block)
            .reduce(|| (true, true), |x, y| (x.0 & y.0, x.1 & y.1));
        return (valid & v, strict & s & valid & v);
    }
    for pq in head.chunks(BLOCK).zip(tail.chunks(BLOCK)) {
        let (v, s) = block(pq);
        valid &= v;
        strict &= s;
        if !valid {
            break;
        }
    }
    (valid, strict && valid)
}

/// Piecewise-linear interpolation through increasing knots `(tk, yk)` at sample instants
/// `i` (in samples), extrapolated linearly at both ends with the first and last slopes.
fn interp_knots(tk: &[f64], yk: &[f64], n: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(n);
    let last = tk.len() - 1;
    let mut j = 0;
    for i in 0..n {
        let t = i as f64;
        while j + 1 < last && tk[j + 1] <= t {
            j += 1;
        }
        let slope = (yk[j + 1] - yk[j]) / (tk[j + 1] - tk[j]);
        out.push(yk[j] + slope * (t - tk[j]));
    }
    out
}

/// A smooth angle from a sampled encoder *count* angle (non-decreasing, with flat runs where
/// the count did not change between samples).
///
/// A count that first shows at sample `j` crossed its boundary somewhere in `(j-1, j]`; we place
/// the crossing at `j - 1/2` and interpolate linearly between crossings (piecewise-constant
/// speed). A strictly increasing input is returned unchanged.
///
/// # Errors
/// `NonFinite`, `NonMonotonic`, `InvalidParameter` if the angle changes fewer than twice.
pub fn angle_from_encoder_counts(angle: &[f64]) -> Result<Vec<f64>, SignalError> {
    smooth_count_angle(angle).map(std::borrow::Cow::into_owned)
}

/// [`angle_from_encoder_counts`], borrowing a strictly increasing input instead of copying it.
pub(crate) fn smooth_count_angle(angle: &[f64]) -> Result<std::borrow::Cow<'_, [f64]>, SignalError> {
    let (valid, strict) = monotone_flags(angle);
    if !valid {
        check_nondecreasing("angle", angle)?; // names the first bad sample
    }
    if strict {
        return Ok(std::borrow::Cow::Borrowed(angle));
    }
    let mut tk = Vec::new();
    let mut yk = Vec::new();
    for j in 1..angle.len() {
        if angle[j] > angle[j - 1] {
            tk.push(j as f64 - 0.5);
            yk.push(angle[j]);
        }
    }
    if tk.len() < 2 {
        return Err(invalid("angle", tk.len() as f64, "an angle that changes at least twice"));
    }
    Ok(std::borrow::Cow::Owned(interp_knots(&tk, &yk, angle.len())))
}

/// A smooth angle from an encoder's count angle sampled at any rate: `angle[i]` is the count
/// `floor(theta(t_i) / Delta)` times `Delta = 2 pi / counts_per_rev` (as
/// [`crate::signal::measure::quantize_encoder_inplace`] makes it), whether a count lasts many
/// samples (flat runs) or several counts pass between samples (a strictly increasing
/// staircase).
///
/// Each sample says that the true angle lies in `[angle[i], angle[i] + Delta)`. Around knots
/// every `h/2` samples, the straight line that fits these intervals best in the minimax sense
/// (least maximum distance to the interval midpoints `angle[i] + Delta/2`; the centre of the
/// lines through all intervals when there are such lines) over `2h + 1` samples gives the
/// knot's angle; the angle is linear between knots (and follows the first / last knot's line
/// beyond them). `h = max(8, round(p / 32))`, `p` the mean samples per revolution: a window
/// of 1/16 revolution. A constant-speed record comes out exact to rounding when the samples
/// pin the line (e.g. a count boundary crossed on a sample, where `floor` of a rounded
/// product may go either way) and to the width of the set of consistent lines otherwise,
/// independently of the counts' phase; the quantisation pattern, which beats between the
/// count and sample rates, is not averaged but bounded.
///
/// Where lines over a revolution miss the intervals (a speed swing, a run-up), the midpoints'
/// weighted least-squares cubic spline with knots every revolution (each midpoint weighted by
/// how tightly the counts around it pin a line) is subtracted first (intervals and angle
/// alike) and added back at the end: the lines then hold over longer windows, which pins the
/// sub-count phase where the count rate passes near a simple fraction of the sample rate
/// (docs/detection.md, "Encoder counts").
///
/// The first and last `h` values lean on one-sided windows: the resonance-residual pipeline
/// leaves them out of the analysed record.
///
/// # Errors
/// `NonFinite`, `NonMonotonic`, `InvalidParameter` for `counts_per_rev == 0`, fewer than
/// `2h + 1` samples or an angle that does not advance.
pub fn angle_from_encoder(angle: &[f64], counts_per_rev: u32) -> Result<Vec<f64>, SignalError> {
    smooth_encoder(angle, counts_per_rev).map(|(v, _)| v)
}

/// Lines `a + b t` through the intervals `[m_j - Delta/2, m_j + Delta/2)` at `t = j - h`
/// (`m.len() = 2h + 1`): the minimax slope `b` and the range `[a_lo, a_hi]` of offsets of the
/// consistent lines with that slope (one point, the minimax offset, when none is consistent).
/// Consistent offsets `[hi - Delta/2, lo + Delta/2]` (empty when reversed) of lines of slope
/// `b` through the intervals of [`interval_line`].
fn offsets_at(m: &[f64], b: f64, delta: f64) -> (f64, f64) {
    let (lo, hi) = envelope(m, b);
    (hi - 0.5 * delta, lo + 0.5 * delta)
}

fn envelope(m: &[f64], b: f64) -> (f64, f64) {
    let h = (m.len() / 2) as f64;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (j, v) in m.iter().enumerate() {
        let r = v - b * (j as f64 - h);
        lo = lo.min(r);
        hi = hi.max(r);
    }
    (lo, hi)
}

/// The slope `b` minimising the vertical width `max_j (m_j - b j) - min_j (m_j - b j)` of the
/// points `(j, m_j)`, exactly: the width is convex and piecewise linear in `b`, its derivative is
/// `j_min(b) - j_max(b)` (the lower hull's vertex attaining the minimum less the upper hull's
/// attaining the maximum), and its minimum is at the hull-edge slope where that turns
/// non-negative. Monotone-chain hulls (the `j` are sorted), then one merge of the edge slopes:
/// O(w).
fn minimax_slope(m: &[f64]) -> f64 {
    let w = m.len();
    if w < 2 {
        return 0.0;
    }
    // cross((a->b), (a->c)) for points (j, m_j)
    let cross =
        |a: usize, b: usize, c: usize| (b as f64 - a as f64) * (m[c] - m[a]) - (m[b] - m[a]) * (c as f64 - a as f64);
    let mut upper: Vec<usize> = Vec::with_capacity(w);
    let mut lower: Vec<usize> = Vec::with_capacity(w);
    for j in 0..w {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], j) >= 0.0 {
            upper.pop();
        }
        upper.push(j);
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], j) <= 0.0 {
            lower.pop();
        }
        lower.push(j);
    }
    let slope = |a: usize, b: usize| (m[b] - m[a]) / (b as f64 - a as f64);
    // walk b upwards: the maximum's vertex moves left along the upper hull (its edge slopes
    // decrease to the right), the minimum's right along the lower hull (slopes increase)
    let (mut iu, mut il) = (upper.len() - 1, 0usize);
    loop {
        let next_u = if iu > 0 { Some(slope(upper[iu - 1], upper[iu])) } else { None };
        let next_l = if il + 1 < lower.len() { Some(slope(lower[il], lower[il + 1])) } else { None };
        let b = match (next_u, next_l) {
            (Some(u), Some(l)) => u.min(l),
            (Some(u), None) => u,
            (None, Some(l)) => l,
            (None, None) => return 0.0,
        };
        if next_u == Some(b) {
            iu -= 1;
        }
        if next_l == Some(b) {
            il += 1;
        }
        if lower[il] >= upper[iu] {
            return b;
        }
    }
}

fn interval_line(m: &[f64], delta: f64) -> (f64, f64, f64) {
    let b = minimax_slope(m);
    let (lo, hi) = envelope(m, b);
    // consistent offsets: hi - Delta/2 <= a <= lo + Delta/2
    let (a_lo, a_hi) = (hi - 0.5 * delta, lo + 0.5 * delta);
    if a_lo <= a_hi {
        (b, a_lo, a_hi)
    } else {
        let a = 0.5 * (lo + hi);
        (b, a, a)
    }
}

/// The weighted least-squares cubic spline of `y` (samples at `i = 0..n`, weights `w`) on
/// uniform knots about `spacing` samples apart, at every sample (None if there are fewer than
/// four samples per knot interval or the normal equations are not positive definite). The
/// B-spline normal equations are banded (three off-diagonals): Cholesky on the band, O(n).
fn weighted_cubic_spline(y: &[f64], w: &[f64], spacing: f64) -> Option<Vec<f64>> {
    let n = y.len();
    let intervals = (((n.max(1) - 1) as f64 / spacing).ceil() as usize).max(1);
    let width = (n.max(1) - 1) as f64 / intervals as f64;
    if width < 4.0 {
        return None;
    }
    let k = intervals + 3;
    // the four uniform cubic B-splines nonzero at sample i: coefficients j..j+4
    let basis = |i: usize| -> (usize, [f64; 4]) {
        let u = i as f64 / width;
        let j = (u.floor() as usize).min(intervals - 1);
        let s = u - j as f64;
        let s2 = s * s;
        let s3 = s2 * s;
        let a = 1.0 - s;
        (
            j,
            [
                a * a * a / 6.0,
                (3.0 * s3 - 6.0 * s2 + 4.0) / 6.0,
                (-3.0 * s3 + 3.0 * s2 + 3.0 * s + 1.0) / 6.0,
                s3 / 6.0,
            ],
        )
    };
    // band[j][d] = G[j, j - d], d = 0..=3; rhs r
    let mut band = vec![[0.0f64; 4]; k];
    let mut r = vec![0.0; k];
    for i in 0..n {
        let (j, b) = basis(i);
        for p in 0..4 {
            r[j + p] += w[i] * b[p] * y[i];
            for q in 0..=p {
                band[j + p][p - q] += w[i] * b[p] * b[q];
            }
        }
    }
    let c = band_cholesky_solve(&band, r)?;
    Some(
        (0..n)
            .map(|i| {
                let (j, b) = basis(i);
                b.iter().zip(&c[j..j + 4]).map(|(b, c)| b * c).sum()
            })
            .collect(),
    )
}

/// Weights for the trend of the midpoints `m` (half-width `h` windows every `h/2` samples):
/// `1 / (s + 0.02)^2`, `s` the slack in counts that a window's minimax line leaves inside
/// its intervals, `1 - (spread of the window about that line) / delta`, clamped to [0, 1].
fn slack_weights(m: &[f64], h: usize, delta: f64) -> Vec<f64> {
    let n = m.len();
    let stride = (h / 2).max(1);
    let centres: Vec<usize> = (h..n - h).step_by(stride).collect();
    let per: Vec<f64> = centres
        .iter()
        .map(|&c| {
            let win = &m[c - h..=c + h];
            let (lo, hi) = envelope(win, minimax_slope(win));
            let s = (1.0 - (hi - lo) / delta).clamp(0.0, 1.0);
            1.0 / ((s + 0.02) * (s + 0.02))
        })
        .collect();
    // each sample takes the weight of the nearest window centre
    (0..n)
        .map(|i| {
            let k = ((i.saturating_sub(h) + stride / 2) / stride).min(per.len() - 1);
            per[k]
        })
        .collect()
}

/// Solve `G c = r` for the symmetric positive definite band `G` (`band[j][d] = G[j, j - d]`,
/// three off-diagonals) by Cholesky on the band (None if `G` is not positive definite).
fn band_cholesky_solve(band: &[[f64; 4]], r: Vec<f64>) -> Option<Vec<f64>> {
    let k = band.len();
    // G = L L^T on the band: l[j][d] = L[j, j - d]
    let mut l = vec![[0.0f64; 4]; k];
    for j in 0..k {
        for d in (1..=3usize.min(j)).rev() {
            let c = j - d;
            let mut v = band[j][d];
            for m in 1..=(3 - d).min(c) {
                v -= l[j][d + m] * l[c][m];
            }
            l[j][d] = v / l[c][0];
        }
        let mut v = band[j][0];
        for d in 1..=3usize.min(j) {
            v -= l[j][d] * l[j][d];
        }
        if !(v > 0.0) {
            return None;
        }
        l[j][0] = v.sqrt();
    }
    // L z = r, then L^T c = z
    let mut c = r;
    for j in 0..k {
        let mut v = c[j];
        for d in 1..=3usize.min(j) {
            v -= l[j][d] * c[j - d];
        }
        c[j] = v / l[j][0];
    }
    for j in (0..k).rev() {
        let mut v = c[j];
        for d in 1..=3 {
            if j + d < k {
                v -= l[j + d][d] * c[j + d];
            }
        }
        c[j] = v / l[j][0];
    }
    Some(c)
}

/// [`angle_from_encoder`] and the samples at each end to leave out (the shortest window's half-width).
pub(crate) fn smooth_encoder(angle: &[f64], counts_per_rev: u32) -> Result<(Vec<f64>, usize), SignalError> {
    use rayon::prelude::*;
    check_nondecreasing("angle", angle)?;
    if counts_per_rev == 0 {
        return Err(invalid("counts_per_rev", 0.0, ">= 1"));
    }
    let n = angle.len();
    let span = if n >= 2 { angle[n - 1] - angle[0] } else { 0.0 };
    if !(span > 0.0) {
        return Err(invalid("angle", span, "an angle that advances"));
    }
    let per_rev = (n - 1) as f64 * TWO_PI / span;
    let h_min = ((per_rev / 32.0).round() as usize).max(8);
    if n < 2 * h_min + 1 {
        return Err(invalid("angle", n as f64, format!("at least {} samples (the smoothing window)", 2 * h_min + 1)));
    }
    let delta = TWO_PI / f64::from(counts_per_rev);
    // midpoints, as deviations from the chord (for precision; lines stay lines)
    let slope = span / (n - 1) as f64;
    let mut mid: Vec<f64> =
        angle.iter().enumerate().map(|(i, a)| a - angle[0] - slope * i as f64 + 0.5 * delta).collect();
    // The window: the longest of 1/32 .. 1 revolution (half-width) over which straight lines
    // still pass through every count interval (within 1 % of a count), probed at 17 places. A short window leaves the
    // sub-count phase undetermined when the counts per sample are near a simple fraction
    // (2.5005 for 5001 counts per revolution at 10 rev/s and 20 kHz: a 1/32-revolution window
    // left errors of 5e-4 rad, one revolution 5e-6 rad, the angle's own vibration); a long one
    // must stay near a line, which a run-up or a speed swing does not.
    let consistent = |mid: &[f64], h: usize| {
        let last = n - 1 - h;
        (0..=16).map(|k| h + (last - h) * k / 16).all(|c| {
            // the minimax line misses no interval by more than 1 % of a count (6e-6 rad at 5000
            // counts: the angle's own vibration may push it that far out of a thin set)
            let win = &mid[c - h..=c + h];
            let (lo, hi) = envelope(win, interval_line(win, delta).0);
            hi - lo <= 1.01 * delta
        })
    };
    let h_rev = (per_rev.round() as usize).max(8);
    // Where the speed varies too much for lines over a revolution (a swing, a run-up), a smooth
    // trend is taken out of the midpoints first: their weighted least-squares cubic spline
    // with knots every revolution, which follows the speed's variation but not the quantisation
    // pattern's sub-count detail. The intervals shift with it, and lines through them hold over
    // longer windows, which pins the sub-count phase where the count rate passes near a
    // simple fraction of the sample rate (a 1 % swing at 1.25 counts per sample: FI 1.057 of
    // the exact angle's with lines on the chord alone).
    let mut trend = None;
    let chord_lines = 2 * h_rev < n && consistent(&mid, h_rev);
    if 2 * h_rev < n && !chord_lines {
        // Each midpoint weighs by how tightly the counts around it pin a line: the slack a
        // 1/32-revolution window's minimax line leaves inside its intervals, in counts (near
        // zero where the count boundaries fall at many phases; 1/q of a count where the count
        // rate rests near p/q counts per sample, where the midpoints' quantisation error has a
        // local mean of up to that much). Unweighted, the trend followed that mean across
        // such stretches: an error of 0.03 count near 1/4 count per sample (1024 counts, 2.4 %
        // swing), FI 1.014 of the exact angle's.
        let weights = slack_weights(&mid, h_min, delta);
        if let Some(tr) = weighted_cubic_spline(&mid, &weights, per_rev.max(8.0)) {
            for (m, t) in mid.iter_mut().zip(&tr) {
                *m -= t;
            }
            trend = Some(tr);
        }
    }
    let h = if chord_lines {
        h_rev
    } else {
        (0..=5)
            .map(|k| ((per_rev / f64::from(1u32 << k)).round() as usize).max(8))
            .find(|&h| 2 * h < n && consistent(&mid, h))
            .unwrap_or(h_min)
    };
    let step = (h / 2).max(1);
    let mut centres: Vec<usize> = (h..n - h).step_by(step).collect();
    if centres.last() != Some(&(n - 1 - h)) {
        centres.push(n - 1 - h);
    }
    let lines: Vec<(f64, f64, f64)> = centres.par_iter().map(|&c| interval_line(&mid[c - h..=c + h], delta)).collect();
    // Knot values: a path through the consistent lines that bends only where it must. Forward,
    // a knot keeps the previous knot's line (value and slope) while that line is consistent
    // with its window; else the nearest consistent value at the same slope, or, if there is
    // none, the nearest at the window's own minimax slope (the knot is pinned). Then backward
    // from the last knot the same way. Between a knot the forward pass pinned and the next one
    // the backward pass pinned, both passes only continue lines through sets the counts leave
    // open (the count rate at a simple fraction of the sample rate, one count per sample at
    // worst): there the knots move from the forward line to the backward one with weights
    // linear in the knot's place, instead of taking the backward line up to where it meets the
    // forward pass's pin (a step of up to a tenth of a count there, at one count per sample).
    let k_n = centres.len();
    let win = |k: usize| &mid[centres[k] - h..=centres[k] + h];
    let step_to = |k: usize, a_pred: f64, b_pred: f64| -> (f64, f64, bool) {
        let (lo, hi) = offsets_at(win(k), b_pred, delta);
        // a count boundary met on a sample may read either count: allow rounding
        if lo <= hi + 1e-9 * delta {
            let a = a_pred.clamp(lo.min(hi), hi.max(lo));
            (a, b_pred, a != a_pred)
        } else {
            let (b, lo, hi) = lines[k];
            (a_pred.clamp(lo, hi), b, true)
        }
    };
    let (mut af, mut bf, mut pin_f) = (vec![0.0; k_n], vec![0.0; k_n], vec![false; k_n]);
    let (mut av, mut bv) = (0.5 * (lines[0].1 + lines[0].2), lines[0].0);
    af[0] = av;
    bf[0] = bv;
    pin_f[0] = true;
    for k in 1..k_n {
        let pinned;
        (av, bv, pinned) = step_to(k, av + bv * (centres[k] - centres[k - 1]) as f64, bv);
        (af[k], bf[k], pin_f[k]) = (av, bv, pinned);
    }
    let (mut ab, mut bb, mut pin_b) = (af.clone(), bf.clone(), vec![false; k_n]);
    pin_b[k_n - 1] = true;
    for k in (0..k_n - 1).rev() {
        let pinned;
        (av, bv, pinned) = step_to(k, av - bv * (centres[k + 1] - centres[k]) as f64, bv);
        (ab[k], bb[k], pin_b[k]) = (av, bv, pinned);
    }
    let mut a = ab.clone();
    let mut slope_k = bb.clone();
    let mut last_pin_f = 0;
    let mut next_pin_b = vec![k_n - 1; k_n];
    for k in (0..k_n - 1).rev() {
        next_pin_b[k] = if pin_b[k] { k } else { next_pin_b[k + 1] };
    }
    for k in 0..k_n {
        if pin_f[k] {
            last_pin_f = k;
        }
        let (l, r) = (last_pin_f, next_pin_b[k]);
        if r <= l || k == r {
            continue; // pinned by the backward pass here, or no open stretch
        }
        let w = (centres[k] - centres[l]) as f64 / (centres[r] - centres[l]) as f64;
        let b = (1.0 - w) * bf[k] + w * bb[k];
        let v = (1.0 - w) * af[k] + w * ab[k];
        let (lo, hi) = offsets_at(win(k), b, delta);
        if lo <= hi + 1e-9 * delta {
            a[k] = v.clamp(lo.min(hi), hi.max(lo));
            slope_k[k] = b;
        }
    }
    let lines: Vec<(f64, f64, f64)> = slope_k.iter().map(|&b| (b, 0.0, 0.0)).collect();
    let mut out = vec![0.0; n];
    let c0 = centres[0];
    for (i, o) in out.iter_mut().enumerate().take(c0 + 1) {
        *o = a[0] + lines[0].0 * (i as f64 - c0 as f64);
    }
    for k in 1..k_n {
        let (ca, cb) = (centres[k - 1], centres[k]);
        for (i, o) in out.iter_mut().enumerate().take(cb + 1).skip(ca) {
            *o = a[k - 1] + (a[k] - a[k - 1]) * (i - ca) as f64 / (cb - ca) as f64;
        }
    }
    let cl = centres[k_n - 1];
    for (i, o) in out.iter_mut().enumerate().skip(cl) {
        *o = a[k_n - 1] + lines[k_n - 1].0 * (i as f64 - cl as f64);
    }
    for (i, o) in out.iter_mut().enumerate() {
        *o += angle[0] + slope * i as f64;
    }
    if let Some(tr) = trend {
        for (o, t) in out.iter_mut().zip(tr) {
            *o += t;
        }
    }
    // the ends are the first and last windows' lines, consistent with every interval there: only
    // the shortest window's worth of samples is left to the one-sided fits
    Ok((out, h_min))
}

/// Mechanical angle (rad, starting at 0 on the first pulse) from a tachometer pulse train.
///
/// Rising crossings of `threshold` (default: half-way between the signal's extremes) are located
/// to a fraction of a sample by linear interpolation; each advances the angle by
/// `2 pi / pulses_per_rev`; the angle is linear between pulses and extrapolated at the ends.
///
/// # Errors
/// `NonFinite`, `InvalidParameter` for `pulses_per_rev == 0` or fewer than two pulses.
pub fn angle_from_tacho(
    signal: &[f64],
    pulses_per_rev: usize,
    threshold: Option<f64>,
) -> Result<Vec<f64>, SignalError> {
    check_finite("tacho", signal)?;
    if pulses_per_rev == 0 {
        return Err(invalid("pulses_per_rev", 0.0, ">= 1"));
    }
    let (lo, hi) = signal.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    let thr = threshold.unwrap_or(0.5 * (lo + hi));
    if !thr.is_finite() {
        return Err(invalid("threshold", thr, "finite"));
    }
    let step = TWO_PI / pulses_per_rev as f64;
    let mut tk = Vec::new();
    let mut yk = Vec::new();
    for i in 1..signal.len() {
        let (x0, x1) = (signal[i - 1], signal[i]);
        if x0 < thr && x1 >= thr {
            tk.push((i - 1) as f64 + (thr - x0) / (x1 - x0));
            yk.push(yk.len() as f64 * step);
        }
    }
    if tk.len() < 2 {
        return Err(invalid("tacho", tk.len() as f64, "at least 2 pulses (rising edges through the threshold)"));
    }
    Ok(interp_knots(&tk, &yk, signal.len()))
}

/// The uniform angle grid chosen for one record.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OrderGrid {
    /// First grid angle (rad) = first angle sample.
    pub theta0: f64,
    /// Grid samples per revolution `p`.
    pub samples_per_rev: usize,
    /// Whole revolutions spanned `R`.
    pub n_revs: usize,
    /// Mean shaft speed over the grid's span, rev/s.
    pub mean_speed_hz: f64,
    /// Slowest and fastest quarter-revolution speeds, rev/s.
    pub min_speed_hz: f64,
    pub max_speed_hz: f64,
    /// Time of the first and of the last grid angle (s, from the first sample).
    pub t_start: f64,
    pub t_end: f64,
    /// Anti-alias low-pass of a grid coarser than the time grid: its cut-off in shaft orders
    /// (`0.45 p`; orders below `0.8` of it pass untouched at every speed), applied in the angle
    /// domain. None: the grid is at least as fine as the time grid at the slowest speed.
    pub anti_alias_order: Option<f64>,
    /// The same cut-off in Hz at the slowest speed (`anti_alias_order x min_speed_hz`).
    pub anti_alias_hz: Option<f64>,
}

impl OrderGrid {
    /// Number of grid samples `R p`.
    #[must_use]
    pub fn len(&self) -> usize {
        self.n_revs * self.samples_per_rev
    }
    /// Never true for a planned grid.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Grid spacing, rad.
    #[must_use]
    pub fn dtheta(&self) -> f64 {
        TWO_PI / self.samples_per_rev as f64
    }
    /// Highest order representable at every speed: below the time grid's Nyquist at the
    /// fastest speed, the angle grid's Nyquist `p / 2` and the pass band of the anti-alias
    /// filter (`0.8` of its cut-off).
    #[must_use]
    pub fn usable_order(&self, fs: f64) -> f64 {
        let mut lim = (0.5 * fs / self.max_speed_hz).min(0.5 * self.samples_per_rev as f64);
        if let Some(oc) = self.anti_alias_order {
            lim = lim.min(0.8 * oc);
        }
        lim
    }

    /// [`Self::usable_order`] in Hz at the fastest speed: band edges (Hz at a nominal speed
    /// `f_nom`) must stay below this value times `f_nom / max_speed_hz`.
    #[must_use]
    pub fn usable_hz(&self, fs: f64) -> f64 {
        self.usable_order(fs) * self.max_speed_hz
    }
}

/// Smallest `16 x 2^a 3^b 5^c >= n`: an FFT-friendly grid density (the record's `R` is
/// whatever it is; keeping `p` smooth keeps `M = R p` fast).
#[must_use]
pub fn next_smooth(n: usize) -> usize {
    let target = n.div_ceil(16);
    let mut best = usize::MAX;
    let mut p2 = 1usize;
    while p2 < 2 * target.max(1) {
        let mut p3 = p2;
        while p3 < 2 * target.max(1) {
            let mut p5 = p3;
            while p5 < target {
                p5 *= 5;
            }
            best = best.min(p5);
            p3 *= 3;
        }
        p2 *= 2;
    }
    16 * best
}

/// Fractional sample index at which the (linearly interpolated) angle reaches `phi`,
/// searching forward from `*j`.
#[inline]
pub(crate) fn time_of_angle(angle: &[f64], phi: f64, j: &mut usize) -> f64 {
    let n = angle.len();
    while *j + 2 < n && angle[*j + 1] <= phi {
        *j += 1;
    }
    let (a0, a1) = (angle[*j], angle[*j + 1]);
    *j as f64 + (phi - a0) / (a1 - a0)
}

/// Points of the Lagrange interpolator used to read the time record between its samples
/// (even; the stencil is centred on the interval holding the point).
pub const INTERP_POINTS: usize = 12;

/// `1 / prod_{k != j} (x_j - x_k)` for the nodes `x_j = j - (N/2 - 1)`, `j = 0..N`:
/// `(-1)^(N-1-j) / (j! (N-1-j)!)`.
const fn lagrange_denominators<const N: usize>() -> [f64; N] {
    let mut c = [0.0; N];
    let mut j = 0;
    while j < N {
        let mut d = 1.0;
        let mut k = 1;
        while k <= j {
            d *= k as f64;
            k += 1;
        }
        let mut k = 1;
        while k < N - j {
            d *= k as f64;
            k += 1;
        }
        c[j] = if (N - 1 - j) % 2 == 0 { 1.0 / d } else { -1.0 / d };
        j += 1;
    }
    c
}

/// `N`-point Lagrange weights at `t` for the nodes `-(N/2-1), .., N/2` (`t` in `[0, 1)`
/// interpolates between nodes 0 and 1; any `t` is accepted, extrapolating). Products of
/// prefix and suffix factors, no division: exact (a unit weight) at the nodes.
#[inline]
#[must_use]
pub fn lagrange_weights<const N: usize>(t: f64) -> [f64; N] {
    let w = lagrange_weights_lanes::<N, 1>([t]);
    let mut out = [0.0; N];
    for (o, wj) in out.iter_mut().zip(&w) {
        *o = wj[0];
    }
    out
}

/// 4-point Lagrange weights (cubic), kept for the periodic read-back of a residual.
#[inline]
pub(crate) fn lagrange4(t: f64) -> [f64; 4] {
    lagrange_weights::<4>(t)
}

/// First stencil index and the offset `t` of the `N`-point interpolation at fractional index `s`
/// of a record of `n >= N` samples (stencil clamped inside the record; `t` in `[0, 1)` away
/// from the ends).
#[inline(always)]
fn stencil_offset<const N: usize>(n: usize, s: f64) -> (usize, f64) {
    let h = (N / 2 - 1) as isize;
    // floor without the libm call (the baseline x86-64 target has no rounding instruction)
    let i = s as isize;
    let fl = if (i as f64) > s { i - 1 } else { i };
    let base = (fl - h).clamp(0, n as isize - N as isize) as usize;
    (base, s - (base as isize + h) as f64)
}

/// First stencil index and weights of the `N`-point interpolation at fractional index `s` of a
/// record of `n >= N` samples (stencil clamped inside the record).
#[inline]
pub(crate) fn stencil<const N: usize>(n: usize, s: f64) -> (usize, [f64; N]) {
    let (base, t) = stencil_offset::<N>(n, s);
    (base, lagrange_weights::<N>(t))
}

/// `N`-point Lagrange interpolation of `x` at fractional index `s`.
#[inline]
pub(crate) fn interp_at<const N: usize>(x: &[f64], s: f64) -> f64 {
    let (base, w) = stencil::<N>(x.len(), s);
    // two partial sums, even and odd terms (as [`interp_lanes`] adds them)
    let (mut even, mut odd) = (0.0, 0.0);
    for (i, (a, b)) in x[base..base + N].iter().zip(&w).enumerate() {
        if i % 2 == 0 {
            even += a * b;
        } else {
            odd += a * b;
        }
    }
    even + odd
}

/// [`lagrange_weights`] at `L` offsets at once, lane by lane the same operations in the same
/// order (so the same weights to the bit), in a form the compiler vectorises across lanes:
/// `w_j = c_j prod_{k<j}(t - x_k) prod_{k>j}(t - x_k)` from prefix and suffix products.
#[inline(always)]
fn lagrange_weights_lanes<const N: usize, const L: usize>(t: [f64; L]) -> [[f64; L]; N] {
    let c: [f64; N] = const { lagrange_denominators::<N>() };
    let off = (N / 2 - 1) as f64;
    // (the prefix products written straight in: zeroing the array first cost a 768-byte
    // memset call per eight grid points)
    let mut wu = [std::mem::MaybeUninit::<[f64; L]>::uninit(); N];
    let mut pre = [1.0; L];
    for (j, wj) in wu.iter_mut().enumerate() {
        wj.write(pre);
        let xj = j as f64 - off;
        for l in 0..L {
            pre[l] *= t[l] - xj;
        }
    }
    // SAFETY: every entry was written just above; `MaybeUninit<T>` has `T`'s layout
    let mut w: [[f64; L]; N] = unsafe { std::mem::transmute_copy(&wu) };
    let mut suf = [1.0; L];
    for j in (0..N).rev() {
        let xj = j as f64 - off;
        for l in 0..L {
            w[j][l] *= suf[l] * c[j];
            suf[l] *= t[l] - xj;
        }
    }
    w
}

/// Grid points interpolated together (lanes of [`lagrange_weights_lanes`]).
const LANES: usize = 8;

/// [`interp_at`] at the `LANES` fractional indices `s`, each the same sum in the same order.
#[inline(always)]
fn interp_lanes<const N: usize>(x: &[f64], s: [f64; LANES]) -> [f64; LANES] {
    let mut base = [0usize; LANES];
    let mut t = [0.0; LANES];
    for l in 0..LANES {
        (base[l], t[l]) = stencil_offset::<N>(x.len(), s[l]);
    }
    let w = lagrange_weights_lanes::<N, LANES>(t);
    // (loops, not `array::from_fn`: that is a call that leaves the AVX2 build)
    let mut xs: [&[f64; N]; LANES] = [&[0.0; N]; LANES];
    for l in 0..LANES {
        xs[l] = x[base[l]..base[l] + N].try_into().expect("stencil inside x");
    }
    // two partial sums per lane, of the even and of the odd terms: independent chains of
    // additions (one chain waited on each addition in turn)
    let (mut even, mut odd) = ([0.0; LANES], [0.0; LANES]);
    for i in (0..N).step_by(2) {
        for l in 0..LANES {
            even[l] += xs[l][i] * w[i][l];
            odd[l] += xs[l][i + 1] * w[i + 1][l];
        }
    }
    let mut acc = [0.0; LANES];
    for l in 0..LANES {
        acc[l] = even[l] + odd[l];
    }
    acc
}

/// Cubic interpolation of the periodic sequence `x` at fractional index `s`.
#[inline]
pub(crate) fn cubic_periodic(x: &[f64], s: f64) -> f64 {
    let m = x.len() as isize;
    let f = s.floor();
    let w = lagrange4(s - f);
    let i = f as isize;
    if i >= 1 && i + 2 < m {
        let i = i as usize;
        return w[0] * x[i - 1] + w[1] * x[i] + w[2] * x[i + 1] + w[3] * x[i + 2];
    }
    let at = |k: isize| x[(k.rem_euclid(m)) as usize];
    w[0] * at(i - 1) + w[1] * at(i) + w[2] * at(i + 1) + w[3] * at(i + 2)
}

/// `x` (time samples of the record whose angle is `angle`) at the angles `theta0 + k dtheta`,
/// one per entry of `out` (the time of each angle by inverse interpolation of `angle`).
fn interpolate_onto(x: &[f64], angle: &[f64], theta0: f64, dtheta: f64, out: &mut [f64]) {
    let avx2 = crate::dynamics::simd::Fma::detect().is_some();
    // the dispatch is inside the closure: a closure does not inherit its caller's target features
    for_grid_chunks(out, |k0, chunk| {
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: the CPU has AVX2 and FMA (detected above)
            return unsafe { interpolate_chunk_avx2(x, angle, theta0, dtheta, k0, chunk) };
        }
        let _ = avx2;
        interpolate_chunk(x, angle, theta0, dtheta, k0, chunk);
    });
}

/// [`interpolate_chunk`] compiled for AVX2 (the same operations: the same values).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn interpolate_chunk_avx2(x: &[f64], angle: &[f64], theta0: f64, dtheta: f64, k0: usize, chunk: &mut [f64]) {
    interpolate_chunk(x, angle, theta0, dtheta, k0, chunk);
}

/// The grid points `k0..k0 + chunk.len()` of [`interpolate_onto`].
#[inline(always)]
fn interpolate_chunk(x: &[f64], angle: &[f64], theta0: f64, dtheta: f64, k0: usize, chunk: &mut [f64]) {
    let mut j = start_index(angle, theta0 + k0 as f64 * dtheta);
    let mut blocks = chunk.chunks_exact_mut(LANES);
    let mut k = k0;
    for block in &mut blocks {
        let mut s = [0.0; LANES];
        for (l, sl) in s.iter_mut().enumerate() {
            *sl = time_of_angle(angle, theta0 + (k + l) as f64 * dtheta, &mut j);
        }
        block.copy_from_slice(&interp_lanes::<INTERP_POINTS>(x, s));
        k += LANES;
    }
    for o in blocks.into_remainder() {
        *o = interp_at::<INTERP_POINTS>(x, time_of_angle(angle, theta0 + k as f64 * dtheta, &mut j));
        k += 1;
    }
}

/// Grid points per parallel chunk.
const CHUNK: usize = 1 << 16;

/// Run `f(first_index, chunk)` over `out` in parallel chunks (rayon).
pub(crate) fn for_grid_chunks<F: Fn(usize, &mut [f64]) + Sync>(out: &mut [f64], f: F) {
    use rayon::prelude::*;
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| f(c * CHUNK, chunk));
}

/// Index `j` with `angle[j] <= phi` from which [`time_of_angle`] may search forward.
#[inline]
pub(crate) fn start_index(angle: &[f64], phi: f64) -> usize {
    angle.partition_point(|&a| a <= phi).saturating_sub(1).min(angle.len().saturating_sub(2))
}

/// Resampler from time to shaft angle; holds FFT plans (anti-alias filter) between runs.
pub struct OrderResampler {
    planner: RealFftPlanner<f64>,
    work: Vec<f64>,
    spec: Vec<Complex64>,
}

impl Default for OrderResampler {
    fn default() -> Self {
        Self::new()
    }
}

impl OrderResampler {
    #[must_use]
    pub fn new() -> Self {
        Self { planner: RealFftPlanner::new(), work: Vec::new(), spec: Vec::new() }
    }

    /// Choose the grid for a record whose mechanical angle is `angle` (rad, strictly increasing)
    /// sampled at `fs`.
    ///
    /// # Arguments
    /// * `samples_per_rev` - grid density `p`; default `ceil(fs / f_min)` rounded up to a
    ///   multiple of 16 (never coarser than the time grid), capped at `8 fs / f_mean`;
    /// * `n_revs` - revolutions to keep from the start; default all whole revolutions.
    ///
    /// # Errors
    /// `InvalidParameter` for fewer than [`INTERP_POINTS`] samples, less than one revolution, bad `fs`, or an
    /// `n_revs` above what the record holds.
    pub fn plan_grid(
        &self,
        angle: &[f64],
        fs: f64,
        samples_per_rev: Option<usize>,
        n_revs: Option<usize>,
    ) -> Result<OrderGrid, SignalError> {
        check_positive("fs", fs)?;
        let n = angle.len();
        if n < INTERP_POINTS {
            return Err(invalid("angle", n as f64, format!("at least {INTERP_POINTS} samples")));
        }
        let theta0 = angle[0];
        let revs = (angle[n - 1] - theta0) / TWO_PI;
        // A record of exactly R revolutions whose last angle is R revolutions less a rounding
        // error still holds R: the last grid point is 1/p revolution before the end.
        let max_revs = (revs + 1e-6).floor() as usize;
        if max_revs < 1 {
            return Err(invalid("angle", revs, "a record spanning at least one revolution"));
        }
        let n_revs = match n_revs {
            None => max_revs,
            Some(r) if r >= 1 && r <= max_revs => r,
            Some(r) => {
                return Err(invalid(
                    "n_revs",
                    r as f64,
                    format!("in [1, {max_revs}] (whole revolutions in the record)"),
                ))
            }
        };
        let theta_end = theta0 + n_revs as f64 * TWO_PI;
        let mut j = start_index(angle, theta_end);
        let i_end = time_of_angle(angle, theta_end, &mut j);
        let t_end = i_end / fs;
        let mean_speed_hz = n_revs as f64 / t_end;
        // Quarter-revolution windows over the span: slowest and fastest speeds.
        let w = ((0.25 * fs / mean_speed_hz).round() as usize).clamp(1, n - 1);
        let last = (i_end.ceil() as usize).min(n - 1);
        let (mut f_min, mut f_max) = (f64::INFINITY, 0.0_f64);
        let mut i = 0;
        while i < last {
            let k = (i + w).min(last);
            let f = (angle[k] - angle[i]) / TWO_PI * fs / (k - i) as f64;
            f_min = f_min.min(f);
            f_max = f_max.max(f);
            i = k;
        }
        if !(f_min > 0.0) {
            return Err(invalid("angle", f_min, "a shaft that keeps turning (speed > 0 in every quarter revolution)"));
        }
        let p = match samples_per_rev {
            Some(p) if p >= 4 => p,
            Some(p) => return Err(invalid("samples_per_rev", p as f64, ">= 4")),
            None => {
                // relative slack 1e-9: fs / f_min = 2000 (1 + 1e-13) is 2000, not 2001
                let want = ((fs / f_min).min(8.0 * fs / mean_speed_hz) * (1.0 - 1e-9)).ceil() as usize;
                next_smooth(want.max(16))
            }
        };
        if p > crate::signal::residual::MAX_SAMPLES_PER_REV {
            let field = if samples_per_rev.is_some() { "samples_per_rev" } else { "fs" };
            let value = if samples_per_rev.is_some() { p as f64 } else { fs };
            return Err(invalid(
                field,
                value,
                format!(
                    "a grid of at most {} samples per revolution (this {} needs {p})",
                    crate::signal::residual::MAX_SAMPLES_PER_REV,
                    if samples_per_rev.is_some() { "request" } else { "sample rate at the record's slowest speed" }
                ),
            ));
        }
        // the grid, its spectrum and the pipeline's working copies: about eight grid-long arrays
        let m = n_revs as f64 * p as f64;
        crate::resources::check_memory(
            &format!("an angle grid of {n_revs} revolutions x {p} samples"),
            8.0 * crate::resources::f64_bytes(m),
            "analyse fewer revolutions (n_revs), a coarser grid (samples_per_rev) or a shorter record",
        )
        .map_err(SignalError::TooLarge)?;
        // a grid coarser than the time grid at the slowest speed could alias: low-pass in orders
        let anti_alias_order = ((p as f64) * f_min < fs * (1.0 - 1e-9)).then_some(0.45 * p as f64);
        let anti_alias_hz = anti_alias_order.map(|o| o * f_min);
        let dtheta = TWO_PI / p as f64;
        let mut j = start_index(angle, theta0 + (n_revs * p - 1) as f64 * dtheta);
        let i_last = time_of_angle(angle, theta0 + (n_revs * p - 1) as f64 * dtheta, &mut j);
        Ok(OrderGrid {
            theta0,
            samples_per_rev: p,
            n_revs,
            mean_speed_hz,
            min_speed_hz: f_min,
            max_speed_hz: f_max,
            t_start: 0.0,
            t_end: i_last / fs,
            anti_alias_order,
            anti_alias_hz,
        })
    }

    /// Zero-phase low-pass of `x` (length n, `per_unit` samples per unit of the axis) at `fc`
    /// (in units of the axis' frequency: Hz for time, orders for angle) by FFT, cosine taper
    /// over `[0.8 fc, fc]`, in place.
    fn lowpass(&mut self, x: &mut Vec<f64>, per_unit: f64, fc: f64) -> Result<(), SignalError> {
        let n = x.len();
        let r2c = self.planner.plan_fft_forward(n);
        let c2r = self.planner.plan_fft_inverse(n);
        self.spec.resize(n / 2 + 1, Complex64::new(0.0, 0.0));
        r2c.process(x, &mut self.spec).map_err(|e| invalid("fft", n as f64, format!("realfft: {e}")))?;
        let df = per_unit / n as f64;
        let f1 = 0.8 * fc;
        for (k, s) in self.spec.iter_mut().enumerate() {
            let f = k as f64 * df;
            let g = if f <= f1 {
                1.0
            } else if f >= fc {
                0.0
            } else {
                0.5 * (1.0 + (PI * (f - f1) / (fc - f1)).cos())
            };
            *s *= g / n as f64;
        }
        self.spec[0].im = 0.0;
        if n % 2 == 0 {
            if let Some(l) = self.spec.last_mut() {
                l.im = 0.0;
            }
        }
        c2r.process(&mut self.spec, x).map_err(|e| invalid("fft", n as f64, format!("realfft: {e}")))?;
        Ok(())
    }

    /// Resample `x` (time samples at `fs`, same length as `angle`) onto `grid`, into `out`
    /// (length `grid.len()`).
    ///
    /// # Errors
    /// `WrongLength`, `NonFinite`.
    pub fn resample_into(
        &mut self,
        x: &[f64],
        angle: &[f64],
        fs: f64,
        grid: &OrderGrid,
        out: &mut [f64],
    ) -> Result<(), SignalError> {
        crate::signal::check_len("x", x, angle.len())?;
        crate::signal::check_len("out", out, grid.len())?;
        check_finite("x", x)?;
        let Some(oc) = grid.anti_alias_order else {
            interpolate_onto(x, angle, grid.theta0, grid.dtheta(), out);
            return Ok(());
        };
        // A coarse grid: resample onto a grid `k` times finer, as fine as the time grid at the
        // slowest speed (so nothing of the time signal aliases there), low-pass it in orders
        // and keep every `k`-th sample. The filter acts on orders, not Hz, so on a run-up it
        // keeps every order below its pass band at every speed.
        let p = grid.samples_per_rev;
        let k = ((fs / grid.min_speed_hz) / p as f64 * (1.0 - 1e-9)).ceil().max(1.0) as usize;
        let m_fine = grid.len() * k;
        crate::resources::check_memory(
            &format!("the anti-alias grid of {} revolutions x {} samples", grid.n_revs, p * k),
            2.0 * crate::resources::f64_bytes(m_fine as f64),
            "use a finer samples_per_rev (no anti-alias grid is then needed) or fewer revolutions",
        )
        .map_err(SignalError::TooLarge)?;
        let mut fine = std::mem::take(&mut self.work);
        fine.clear();
        fine.resize(m_fine, 0.0);
        interpolate_onto(x, angle, grid.theta0, grid.dtheta() / k as f64, &mut fine);
        self.lowpass(&mut fine, (p * k) as f64, oc)?;
        out.iter_mut().zip(fine.iter().step_by(k)).for_each(|(o, v)| *o = *v);
        self.work = fine;
        Ok(())
    }

    /// Resample onto a new grid vector.
    ///
    /// # Errors
    /// As [`Self::resample_into`].
    pub fn resample(&mut self, x: &[f64], angle: &[f64], fs: f64, grid: &OrderGrid) -> Result<Vec<f64>, SignalError> {
        let mut out = vec![0.0; grid.len()];
        self.resample_into(x, angle, fs, grid, &mut out)?;
        Ok(out)
    }
}

/// Map an angle-domain sequence `r` on `grid` (periodic over the grid's `R` revolutions, as an
/// IFFT output is) back to the time samples whose angle lies on the grid's span.
/// Returns `(first_sample_index, values)`.
#[must_use]
pub fn angle_to_time(r: &[f64], angle: &[f64], grid: &OrderGrid) -> (usize, Vec<f64>) {
    let span = grid.n_revs as f64 * TWO_PI;
    let dtheta = grid.dtheta();
    let i0 = angle.partition_point(|&a| a < grid.theta0);
    let i1 = angle.partition_point(|&a| a - grid.theta0 < span).max(i0);
    let mut vals = vec![0.0; i1 - i0];
    let sub = &angle[i0..i1];
    for_grid_chunks(&mut vals, |k0, chunk| {
        for (k, v) in chunk.iter_mut().enumerate() {
            *v = cubic_periodic(r, (sub[k0 + k] - grid.theta0) / dtheta);
        }
    });
    (i0, vals)
}

/// Time-synchronous average of an angle-domain record `y` over whole periods of `period`
/// samples: `a_j = (1/N) sum_{n<N} y[n period + j]`, `N = y.len() / period` (must divide).
///
/// In the frequency domain this keeps every `N`-th bin of the record's DFT (orders that repeat
/// every period) with the 0-pk amplitude unchanged, and divides the variance of white noise
/// by `N`.
///
/// # Errors
/// `InvalidParameter` for a period of 0 or one that does not divide the length.
pub fn synchronous_average(y: &[f64], period: usize) -> Result<Vec<f64>, SignalError> {
    if period == 0 || y.is_empty() || !y.len().is_multiple_of(period) {
        return Err(invalid("period", period as f64, format!("a divisor (>= 1) of the record length {}", y.len())));
    }
    let n = y.len() / period;
    let mut a = vec![0.0; period];
    for chunk in y.chunks_exact(period) {
        a.iter_mut().zip(chunk).for_each(|(o, v)| *o += v);
    }
    let inv = 1.0 / n as f64;
    a.iter_mut().for_each(|v| *v *= inv);
    Ok(a)
}

#[cfg(test)]
mod minimax_tests {
    use super::{envelope, minimax_slope};

    #[test]
    fn the_hull_slope_is_the_minimax_of_a_dense_scan() {
        // staircase-like midpoints: a line, count quantisation and a wiggle; the scan's
        // slope step 1e-6 is far below the width's breakpoints' spacing
        for (rate, wiggle) in [(2.5, 0.0), (2.5005, 0.0), (1.25, 0.03), (0.4, 0.2), (7.3, 0.1)] {
            let m: Vec<f64> = (0..301)
                .map(|j| {
                    let x = rate * j as f64 + wiggle * (0.05 * j as f64).sin();
                    x.floor() + 0.5 - rate * j as f64
                })
                .collect();
            let width = |b: f64| {
                let (lo, hi) = envelope(&m, b);
                hi - lo
            };
            let b = minimax_slope(&m);
            let best = (-20000..=20000).map(|k| k as f64 * 1e-6).map(width).fold(f64::INFINITY, f64::min);
            assert!(width(b) <= best + 1e-12, "rate {rate}: {} against the scan's {best}", width(b));
        }
    }
}

#[cfg(test)]
mod spline_tests {
    use super::weighted_cubic_spline;
    use nalgebra::{DMatrix, DVector};

    fn lsq_cubic_spline(y: &[f64], spacing: f64) -> Option<Vec<f64>> {
        weighted_cubic_spline(y, &vec![1.0; y.len()], spacing)
    }

    /// The uniform cubic B-spline basis of `weighted_cubic_spline` at `x = 0..n`, as a dense
    /// design matrix.
    fn design(n: usize, spacing: f64) -> DMatrix<f64> {
        let intervals = (((n - 1) as f64 / spacing).ceil() as usize).max(1);
        let width = (n - 1) as f64 / intervals as f64;
        // B_j(u) for the cardinal cubic B-spline centred on knot j - 1 (support [j-3, j+1])
        let b = |x: f64| {
            let x = x.abs();
            if x < 1.0 {
                (4.0 - 6.0 * x * x + 3.0 * x * x * x) / 6.0
            } else if x < 2.0 {
                (2.0 - x).powi(3) / 6.0
            } else {
                0.0
            }
        };
        DMatrix::from_fn(n, intervals + 3, |i, j| b(i as f64 / width - (j as f64 - 1.0)))
    }

    #[test]
    fn a_cubic_is_reproduced_and_the_fit_is_the_dense_least_squares_one() {
        let n = 3001;
        // a cubic lies in the spline space: reproduced to rounding
        let cubic: Vec<f64> = (0..n)
            .map(|i| {
                let x = i as f64 / 1000.0;
                0.3 - 1.2 * x + 0.7 * x * x - 0.11 * x * x * x
            })
            .collect();
        let fit = lsq_cubic_spline(&cubic, 250.0).unwrap();
        let worst = fit.iter().zip(&cubic).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst < 1e-12, "{worst:e}");
        // rough data: the same values as the dense least-squares solution (SVD) on the basis
        let mut v = 0.123_f64;
        let y: Vec<f64> = (0..n)
            .map(|i| {
                v = (v * 3.987 + 0.314).fract();
                (i as f64 * 0.01).sin() + 0.3 * (v - 0.5) + (i % 7) as f64 * 0.01
            })
            .collect();
        let fit = lsq_cubic_spline(&y, 250.0).unwrap();
        let a = design(n, 250.0);
        let c = a.clone().svd(true, true).solve(&DVector::from_vec(y.clone()), 1e-14).unwrap();
        let dense = &a * c;
        let worst = fit.iter().zip(dense.iter()).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst < 1e-11, "{worst:e}");
        // weighted: the dense weighted least-squares solution (rows scaled by sqrt(w))
        let w: Vec<f64> = (0..n).map(|i| if (i / 400) % 3 == 1 { 1e-3 } else { 1.0 + (i % 5) as f64 }).collect();
        let fit = weighted_cubic_spline(&y, &w, 250.0).unwrap();
        let sw = DVector::from_iterator(n, w.iter().map(|v| v.sqrt()));
        let aw = DMatrix::from_fn(n, a.ncols(), |i, j| a[(i, j)] * sw[i]);
        let yw = DVector::from_iterator(n, y.iter().zip(sw.iter()).map(|(y, s)| y * s));
        let c = aw.svd(true, true).solve(&yw, 1e-14).unwrap();
        let dense = &a * c;
        let worst = fit.iter().zip(dense.iter()).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst < 1e-10, "{worst:e}");
    }
}
