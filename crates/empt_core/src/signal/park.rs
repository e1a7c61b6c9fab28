//! Park transform, amplitude-invariant, q axis leading d by 90 deg.
//!
//! Inverse (the phase order of (5.11)):
//! `i_a = i_d cos th - i_q sin th`, `i_b` and `i_c` the same at `th - 2pi/3` and `th + 2pi/3`,
//! with `th` the *electrical* angle (`pole_pairs x` mechanical). A balanced set of amplitude `I`
//! gives `|i_dq| = I` (amplitude invariant). The zero-sequence component is discarded.

use crate::error::SignalError;
use crate::signal::{check_finite, check_len};
use std::f64::consts::PI;

const SHIFT: f64 = 2.0 * PI / 3.0;

/// `sin` and `cos` along a sequence of angles that changes little from one sample to the next:
/// the exact `sin_cos` at an anchor angle, then the angle-sum identities with a Taylor series of
/// the small offset (`|offset| <= REACH`, truncation below 3e-19), re-anchored whenever the
/// offset exceeds `REACH`. Agrees with `sin_cos` to a few units in the last place, at a fraction
/// of its cost when the angle advances by less than `REACH` per sample (the electrical angle of
/// a record sampled at 20-50 kHz advances by ~1e-3 rad).
#[derive(Debug, Clone, Copy)]
pub(crate) struct SinCosTrack {
    anchor: f64,
    s: f64,
    c: f64,
}

impl SinCosTrack {
    const REACH: f64 = 0.0625;

    pub(crate) fn new() -> Self {
        SinCosTrack { anchor: f64::NAN, s: 0.0, c: 1.0 }
    }

    /// `(sin phi, cos phi)`.
    #[inline]
    pub(crate) fn at(&mut self, phi: f64) -> (f64, f64) {
        let d = phi - self.anchor;
        if !(d.abs() <= Self::REACH) {
            let (s, c) = phi.sin_cos();
            *self = SinCosTrack { anchor: phi, s, c };
            return (s, c);
        }
        self.rotated(d)
    }

    /// `(sin, cos)` of the anchor plus `d` (`|d| <= REACH`): the angle-sum identities with the
    /// Taylor series of `sin d` and `cos d`, Horner in `d^2` with the reciprocals as constants
    /// (a division per term would cost more than the `sin_cos` it replaces).
    #[inline(always)]
    fn rotated(&self, d: f64) -> (f64, f64) {
        let d2 = d * d;
        let sd = d
            * (1.0
                - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0) * (1.0 - d2 * (1.0 / 72.0)))));
        let cd = 1.0
            - d2 * 0.5
                * (1.0
                    - d2 * (1.0 / 12.0)
                        * (1.0 - d2 * (1.0 / 30.0) * (1.0 - d2 * (1.0 / 56.0) * (1.0 - d2 * (1.0 / 90.0)))));
        (self.s * cd + self.c * sd, self.c * cd - self.s * sd)
    }

    /// [`Self::at`] at `L` successive angles: lane by lane the same operations (the same
    /// values to the bit) when all are within reach of the anchor, else one at a time.
    #[inline(always)]
    pub(crate) fn at_lanes<const L: usize>(&mut self, phi: [f64; L]) -> ([f64; L], [f64; L]) {
        let mut d = [0.0; L];
        let mut near = true;
        for l in 0..L {
            d[l] = phi[l] - self.anchor;
            near &= d[l].abs() <= Self::REACH;
        }
        let (mut s, mut c) = ([0.0; L], [0.0; L]);
        if !near {
            for l in 0..L {
                (s[l], c[l]) = self.at(phi[l]);
            }
            return (s, c);
        }
        for l in 0..L {
            (s[l], c[l]) = self.rotated(d[l]);
        }
        (s, c)
    }
}

/// One sample abc -> dq at electrical angle `theta_e` (the kernel of every Park transform in
/// empt: the simulator's phase-current channels and the detection pipeline).
#[inline]
#[must_use]
pub fn abc_to_dq_sample(abc: [f64; 3], theta_e: f64) -> (f64, f64) {
    abc_to_dq_at(abc, theta_e.sin_cos())
}

/// [`abc_to_dq_sample`] given `(sin, cos)` of the electrical angle.
#[inline]
fn abc_to_dq_at(abc: [f64; 3], (sa, ca): (f64, f64)) -> (f64, f64) {
    // cos/sin of th -+ 2pi/3 from the angle-sum identities: one sin_cos per sample
    let (s3, c3) = SHIFT.sin_cos();
    let (cb, sb) = (ca * c3 + sa * s3, sa * c3 - ca * s3);
    let (cc, sc) = (ca * c3 - sa * s3, sa * c3 + ca * s3);
    ((2.0 / 3.0) * (abc[0] * ca + abc[1] * cb + abc[2] * cc), -(2.0 / 3.0) * (abc[0] * sa + abc[1] * sb + abc[2] * sc))
}

/// One sample dq -> abc at electrical angle `theta_e`, inverse of [`abc_to_dq_sample`].
#[inline]
#[must_use]
pub fn dq_to_abc_sample(d: f64, q: f64, theta_e: f64) -> [f64; 3] {
    dq_to_abc_at(d, q, theta_e.sin_cos())
}

/// [`dq_to_abc_sample`] given `(sin, cos)` of the electrical angle.
#[inline]
pub(crate) fn dq_to_abc_at(d: f64, q: f64, (sa, ca): (f64, f64)) -> [f64; 3] {
    let (s3, c3) = SHIFT.sin_cos();
    let (cb, sb) = (ca * c3 + sa * s3, sa * c3 - ca * s3);
    let (cc, sc) = (ca * c3 - sa * s3, sa * c3 + ca * s3);
    [d * ca - q * sa, d * cb - q * sb, d * cc - q * sc]
}

/// The phase currents `[a, b, c]` of `n` samples appended to `out` (`dqe(k)`: the d and q
/// currents and the electrical angle of sample `k`), the sine and cosine followed by `track`,
/// [`LANES`] samples at a time: the same values to the bit as
/// `dq_to_abc_at(d, q, track.at(theta))` sample by sample (see [`SinCosTrack::at_lanes`]).
#[inline(always)]
pub(crate) fn dq_to_abc_track<F: Fn(usize) -> (f64, f64, f64)>(
    track: &mut SinCosTrack,
    n: usize,
    dqe: F,
    out: &mut Vec<f64>,
) {
    out.reserve(3 * n);
    let whole = n - n % LANES;
    for i in (0..whole).step_by(LANES) {
        let (mut d, mut q, mut phi) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            (d[l], q[l], phi[l]) = dqe(i + l);
        }
        let (sa, ca) = track.at_lanes(phi);
        let mut abc = [0.0; 3 * LANES];
        for l in 0..LANES {
            let [a, b, c] = dq_to_abc_at(d[l], q[l], (sa[l], ca[l]));
            (abc[3 * l], abc[3 * l + 1], abc[3 * l + 2]) = (a, b, c);
        }
        out.extend_from_slice(&abc);
    }
    for i in whole..n {
        let (d, q, phi) = dqe(i);
        out.extend(dq_to_abc_at(d, q, track.at(phi)));
    }
}

/// abc -> dq at the electrical angles `theta_e`, written into `d` and `q`.
///
/// # Errors
/// `WrongLength` if the slices differ in length, `NonFinite` on NaN/inf input.
pub fn abc_to_dq_into(
    a: &[f64],
    b: &[f64],
    c: &[f64],
    theta_e: &[f64],
    d: &mut [f64],
    q: &mut [f64],
) -> Result<(), SignalError> {
    let n = theta_e.len();
    for (name, x) in [("current[:, 0]", a), ("current[:, 1]", b), ("current[:, 2]", c)] {
        check_len(name, x, n)?;
        check_finite(name, x)?;
    }
    check_finite("angle", theta_e)?;
    check_len("d", d, n)?;
    check_len("q", q, n)?;
    let mut track = SinCosTrack::new();
    for i in 0..n {
        (d[i], q[i]) = abc_to_dq_at([a[i], b[i], c[i]], track.at(theta_e[i]));
    }
    Ok(())
}

/// abc -> dq; returns `(d, q)`.
///
/// ```
/// use empt_core::signal::{abc_to_dq, dq_to_abc};
/// let th: Vec<f64> = (0..50).map(|k| 0.1 * k as f64).collect();
/// let (a, b, c) = dq_to_abc(&vec![-4.0; 50], &vec![-3.5; 50], &th).unwrap();
/// let (d, q) = abc_to_dq(&a, &b, &c, &th).unwrap();
/// assert!((d[7] + 4.0).abs() < 1e-12 && (q[7] + 3.5).abs() < 1e-12);
/// ```
///
/// # Errors
/// As [`abc_to_dq_into`].
pub fn abc_to_dq(a: &[f64], b: &[f64], c: &[f64], theta_e: &[f64]) -> Result<(Vec<f64>, Vec<f64>), SignalError> {
    let n = theta_e.len();
    let (mut d, mut q) = (vec![0.0; n], vec![0.0; n]);
    abc_to_dq_into(a, b, c, theta_e, &mut d, &mut q)?;
    Ok((d, q))
}

/// dq -> abc at the electrical angles `theta_e`; returns `(a, b, c)`.
///
/// # Errors
/// `WrongLength`, `NonFinite`.
pub fn dq_to_abc(d: &[f64], q: &[f64], theta_e: &[f64]) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>), SignalError> {
    let n = theta_e.len();
    check_len("d", d, n)?;
    check_len("q", q, n)?;
    check_finite("d", d)?;
    check_finite("q", q)?;
    check_finite("angle", theta_e)?;
    let mut out = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        [out.0[i], out.1[i], out.2[i]] = dq_to_abc_sample(d[i], q[i], theta_e[i]);
    }
    Ok(out)
}

/// One dq component (or the magnitude) of the phase currents at the *mechanical* angle
/// `theta_m` times `pole_pairs`, into `out`: the pipeline's step 1 without storing both axes.
///
/// # Errors
/// `WrongLength`, `NonFinite`.
pub(crate) fn park_component(
    phases: Phases<'_>,
    theta_m: &[f64],
    pole_pairs: f64,
    component: crate::signal::Component,
    out: &mut [f64],
) -> Result<(), SignalError> {
    let n = theta_m.len();
    match phases {
        Phases::Columns(a, b, c) => {
            for (name, x) in [("current[:, 0]", a), ("current[:, 1]", b), ("current[:, 2]", c)] {
                check_len(name, x, n)?;
                check_finite(name, x)?;
            }
        }
        Phases::Rows(r) => crate::signal::check_rows("current", r, 3, n)?,
    }
    check_len("out", out, n)?;
    let avx2 = crate::dynamics::simd::Fma::detect().is_some();
    // in parallel chunks (rayon), each dispatched inside its closure (a closure does not
    // inherit its caller's target features)
    crate::signal::order::for_grid_chunks(out, |i0, chunk| {
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: the CPU has AVX2 and FMA (detected above)
            return unsafe { park_chunk_avx2(phases, theta_m, pole_pairs, component, i0, chunk) };
        }
        let _ = avx2;
        park_chunk(phases, theta_m, pole_pairs, component, i0, chunk);
    });
    Ok(())
}

/// Three phase currents: columns, or the rows of a row-major `(n, 3)` array.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Phases<'a> {
    Columns(&'a [f64], &'a [f64], &'a [f64]),
    Rows(&'a [f64]),
}

/// [`park_chunk`] compiled for AVX2 (the same operations: the same values).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn park_chunk_avx2(
    phases: Phases<'_>,
    theta_m: &[f64],
    pole_pairs: f64,
    component: crate::signal::Component,
    i0: usize,
    chunk: &mut [f64],
) {
    park_chunk(phases, theta_m, pole_pairs, component, i0, chunk);
}

/// Lanes of the Park transform (samples transformed together).
const LANES: usize = 4;

/// The samples `i0..i0 + chunk.len()` of [`park_component`].
#[inline(always)]
fn park_chunk(
    phases: Phases<'_>,
    theta_m: &[f64],
    pole_pairs: f64,
    component: crate::signal::Component,
    i0: usize,
    chunk: &mut [f64],
) {
    use crate::signal::Component;
    // one loop per layout and component, so that the lanes' arithmetic has no branch in it
    macro_rules! run {
        ($abc:expr) => {
            match component {
                Component::Q => park_lanes::<_, 0>($abc, theta_m, pole_pairs, i0, chunk),
                Component::D => park_lanes::<_, 1>($abc, theta_m, pole_pairs, i0, chunk),
                Component::Magnitude => park_lanes::<_, 2>($abc, theta_m, pole_pairs, i0, chunk),
            }
        };
    }
    match phases {
        Phases::Columns(a, b, c) => run!(|i: usize| (a[i], b[i], c[i])),
        Phases::Rows(r) => run!(|i: usize| (r[3 * i], r[3 * i + 1], r[3 * i + 2])),
    }
}

/// The component `C` (0 q, 1 d, 2 the magnitude) of the phases `abc(i)` at the angles
/// `theta_m` for the samples of `chunk`, `LANES` at a time.
#[inline(always)]
fn park_lanes<F: Fn(usize) -> (f64, f64, f64), const C: u8>(
    abc: F,
    theta_m: &[f64],
    pole_pairs: f64,
    i0: usize,
    chunk: &mut [f64],
) {
    let (s3, c3) = SHIFT.sin_cos();
    // i_d = 2/3 sum i_x cos th_x, i_q = -2/3 sum i_x sin th_x with th_b,c = th -+ 2pi/3:
    // sum over b, c of cos th_x = ca c3 (b + c) + sa s3 (b - c), etc.
    #[inline(always)]
    fn one<const C: u8>(a: f64, bp: f64, bm: f64, sa: f64, ca: f64, s3: f64, c3: f64) -> f64 {
        let d = || (2.0 / 3.0) * (a * ca + bp * ca * c3 + bm * sa * s3);
        let q = || -(2.0 / 3.0) * (a * sa + bp * sa * c3 - bm * ca * s3);
        match C {
            0 => q(),
            1 => d(),
            _ => d().hypot(q()),
        }
    }
    // sin and cos tracked along the slowly advancing angle
    let mut track = SinCosTrack::new();
    let n = chunk.len();
    let th = &theta_m[i0..i0 + n];
    let whole = n - n % LANES;
    for i in (0..whole).step_by(LANES) {
        let mut phi = [0.0; LANES];
        let (mut a, mut bp, mut bm) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            phi[l] = pole_pairs * th[i + l];
            let (x, y, z) = abc(i0 + i + l);
            (a[l], bp[l], bm[l]) = (x, y + z, y - z);
        }
        let (sa, ca) = track.at_lanes(phi);
        let out: &mut [f64; LANES] = (&mut chunk[i..i + LANES]).try_into().expect("a whole lane");
        for l in 0..LANES {
            out[l] = one::<C>(a[l], bp[l], bm[l], sa[l], ca[l], s3, c3);
        }
    }
    for i in whole..n {
        let (x, y, z) = abc(i0 + i);
        let (sa, ca) = track.at(pole_pairs * th[i]);
        chunk[i] = one::<C>(x, y + z, y - z, sa, ca, s3, c3);
    }
}

#[cfg(test)]
mod tests {
    use super::SinCosTrack;

    #[test]
    fn tracked_sin_cos_agrees_with_sin_cos() {
        // slow and fast advances, a jump back, large angles
        let mut phis = vec![];
        let mut phi = 1234.5;
        for k in 0..200_000 {
            phi += match k % 5000 {
                0 => -3.0,
                1..=99 => 0.06,
                _ => 2.5e-3 * (1.0 + 0.3 * (k as f64 * 1e-3).sin()),
            };
            phis.push(phi);
        }
        let mut t = SinCosTrack::new();
        let mut worst: f64 = 0.0;
        for &p in &phis {
            let (s, c) = t.at(p);
            let (s0, c0) = p.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 2e-15, "{worst:e}");
    }
}
