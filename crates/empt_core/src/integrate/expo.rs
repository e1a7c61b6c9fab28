//! The exponential stepper: exponential time differencing on the linearisation of each
//! element-state combination (ETD2RK of Cox & Matthews 2002, J. Comput. Phys. 176, with its
//! embedded exponential-Euler estimate).
//!
//! Between two events every element state is held, so the equations read `y' = J y + F(t, y)`
//! with `J` the Jacobian of the combination (central differences at the state where it is first
//! met) and `F = f - J y` the remainder: the constant forcing of the combination, the machines'
//! small nonlinearity (products of deviations) and any explicit time dependence. The linear part
//! is propagated exactly in the real modal basis of `J` (`J P = P B`, `B` block diagonal with a
//! real eigenvalue or a block `[[a, b], [-b, a]]` per conjugate pair `a + ib`); the remainder by
//! the exponential trapezoid
//!
//! ```text
//!   a       = e^{hJ} y_n + h phi1(hJ) F(t_n, y_n)                     exponential Euler
//!   y_{n+1} = a + h phi2(hJ) (F(t_n + h, a) - F(t_n, y_n))            ETD2RK, order 2
//! ```
//!
//! The error estimate is the step's own local error where the last step was on the same basis
//! (the remainder's curvature through the modal kernel, and the predictor's part:
//! [`Expo::curvature_error`]), else `y_{n+1} - a`, the first-order method's. The dense output
//! is the same formula at any `tau` in `[0, h]` with the remainder linear in time between its
//! two samples: exact, like the step itself, for a linear model with constant forcing. A sample
//! costs a few complex multiplies per mode (the exponentials follow the output grid by one
//! multiply each) and one row of `P` per recorded state, whatever the frequencies in the model;
//! the step is bounded by the events and the remainder's smoothness, not by the kHz modes an
//! explicit method must resolve.
//!
//! Each combination's decomposition is cached (at most [`CACHE_MAX`]). One that cannot be
//! trusted (a defective or ill-conditioned eigenbasis: a free gear inside its backlash gap
//! without drag is a Jordan block) is integrated by DOPRI5 instead, and so is the rest of a run
//! whose combinations do not repeat (each would cost a decomposition for a few steps).
//! With backlash the step is also held below `0.5 / max |Im lambda|`, so that a gap cannot be
//! crossed and left again within one step unseen (the driver checks the gaps at step ends).
//!
//! A step to an event closer than `0.1 / max |lambda|` (two meshes switching a microsecond
//! apart, two steps in three on the testbed) is DOPRI5's: every mode is smooth over it, so
//! DOPRI5 is accurate there to below `1e-9` of each mode's amplitude in one step of six
//! right-hand sides, and its polynomial dense output makes the event search cheaper than the
//! modal one (`Stats::short_steps` counts them).

use super::rk::Rk;
use super::tableau::Dp5;
use super::{combination, lane_sum, largest_error, Grid, Projection, Stats, Stepper};
use crate::dynamics::{simd, Dynamics, Modes};
use crate::error::EmptError;
use nalgebra::{Complex, DMatrix};
use rustc_hash::FxHashMap as HashMap;
use std::cell::RefCell;
use std::rc::Rc;

type C64 = Complex<f64>;
/// An event function's modal row, keyed by its weights (state index, weight's bits).
type RowCache = HashMap<Vec<(usize, u64)>, Rc<Vec<f64>>>;
/// The modal coordinates at the last four event-function probes of step `step` (`theta` NaN:
/// an empty entry), replaced oldest first; the buffers are kept from step to step.
#[derive(Debug, Default)]
struct Probes {
    step: u64,
    theta: [f64; 4],
    w: Vec<Vec<f64>>,
    next: usize,
}

/// Decompositions kept at once (a full cache is emptied).
const CACHE_MAX: usize = 256;
/// After this many decompositions, a run that meets a new combination more often than once in
/// [`MISS_RATIO`] changes of combination goes on with DOPRI5.
const MISS_FLOOR: u64 = 64;
const MISS_RATIO: u64 = 4;
/// Trust limits of a modal basis (balanced, unit columns): the relative residual of
/// `J P = P B` and the 1-norm condition number of `P`.
const MAX_RESIDUAL: f64 = 1e-9;
const MAX_CONDITION: f64 = 1e8;
/// `|lambda| h` (for every eigenvalue, `h` the step to the next predicted event) below which
/// DOPRI5 takes the step: its local error there is below `1e-9` of every mode's amplitude.
const SHORT_BELOW: f64 = 0.1;
/// The spectral radius of a combination not yet decomposed, against the largest of those that
/// are: a mode change moves the fastest mode by less than this (by 20% on the testbed, whose
/// 30 combinations have radii from 3.48e4 to 4.16e4 1/s); where it moves more, DOPRI5's own
/// error control still holds the short step to the tolerance.
const RHO_MARGIN: f64 = 1.25;
/// `|lambda tau|` below which a mode's phi functions are summed as series.
const SERIES_BELOW: f64 = 0.1;
/// The weight of the curvature estimate ([`Expo::curvature_error`]) against `rtol`. It bounds
/// a step's own local error, so a record's error grows as `rtol^(2/3)` and exceeds `rtol` at
/// tight tolerances (with weight 1: 36x rtol on the run-up of `tests/expo.rs` at 1e-6); taken
/// 20x, a record at a given `rtol` is about as accurate as DOPRI5's (the rattle rig,
/// `benches/expo_models.py`; 4x rtol on the run-up at 1e-6). The work for a given error does
/// not depend on it.
const CURVATURE_WEIGHT: f64 = 20.0;

/// One modal coordinate: a real eigenvalue (column `col` of `P`) or a conjugate pair (columns
/// `col`, `col + 1` = real and imaginary part of the eigenvector of `lam`, `Im lam > 0`; the
/// complex coordinate is `w[col] - i w[col + 1]`).
#[derive(Debug, Clone, Copy)]
struct Slot {
    col: usize,
    pair: bool,
    lam: C64,
    /// `|lam|` and `1 / lam` (infinite for a zero eigenvalue, then never used: the series is)
    lam_abs: f64,
    inv: C64,
}

impl Slot {
    fn new(col: usize, pair: bool, lam: C64) -> Self {
        Slot { col, pair, lam, lam_abs: lam.norm(), inv: lam.inv() }
    }
}

/// The real modal basis of one combination's Jacobian.
#[derive(Debug)]
struct Decomp {
    /// `P` and `P^-1`
    p: Dense,
    pinv: Dense,
    slots: Vec<Slot>,
    /// `(e^{lam dt}, dt phi1(lam dt), dt^2 phi2(lam dt))` per slot for the output spacing `dt`:
    /// a sample from the one before in three complex multiplies
    grid: Vec<(C64, C64, C64)>,
    /// the largest `|Im lambda|` (rad/s)
    max_freq: f64,
    /// the spectral radius `max |lambda|` (1/s)
    rho: f64,
    /// `P` by slot, row-major `n x 2 np` (`np` the slots padded to whole lanes of four, the
    /// padding zero), each row the real then the imaginary weights: a state's increment is `sum_k re[i, k] Re dz_k + im[i, k] Im dz_k` for the complex modal
    /// increments `dz`
    p_slot: Vec<f64>,
    /// the rows `sum_j c_j P[j, :]` of the event functions met (keyed by their weights)
    rows: RefCell<RowCache>,
    /// the same of the recorded combinations ([`Grid::lin`]), in the layout of `p_slot`
    slot_rows: RefCell<RowCache>,
    /// the slots' eigenvalues, real and imaginary parts (for [`Exps::at`])
    lam_re: Vec<f64>,
    lam_im: Vec<f64>,
    /// lanes of four holding a pair: the pairs are the first slots, so the lanes from here on
    /// are real modes, whose imaginary parts stay zero (the output samples skip them)
    pair_lanes: usize,
}

/// `e^{lam_k tau}` of every slot `k`, computed four slots at a time ([`super::cexp`]), with
/// its buffers.
#[derive(Default)]
struct Exps {
    x: Vec<f64>,
    y: Vec<f64>,
    re: Vec<f64>,
    im: Vec<f64>,
}

impl Exps {
    /// `e^{lam_k tau}` of the slots of `d` (slot `k` then is `self.e(k)`).
    fn at(&mut self, d: &Decomp, tau: f64) -> &Self {
        let Exps { x, y, re, im } = self;
        x.clear();
        x.extend(d.lam_re.iter().map(|l| l * tau));
        y.clear();
        y.extend(d.lam_im.iter().map(|l| l * tau));
        re.resize(x.len(), 0.0);
        im.resize(x.len(), 0.0);
        super::cexp::exp_complex(x, y, re, im);
        self
    }

    #[inline]
    fn e(&self, k: usize) -> C64 {
        C64::new(self.re[k], self.im[k])
    }
}

/// The increments `dz = z - z0` of the complex modal coordinates from the step's start to the
/// last output sample (real parts in `dz[..np]`, imaginary parts in `dz[np..]`, one entry per
/// slot, zero in the padding to `np`, the slot count rounded up to whole lanes of four),
/// followed along the output grid, with the step's constants.
#[derive(Debug, Default)]
struct SampleCache {
    step: u64,
    tau: f64,
    /// slots, and slots padded to whole lanes
    ns: usize,
    np: usize,
    dz: Vec<f64>,
    /// `dz(s + dt) = e dz(s) + c1 + c2 s`
    er: Vec<f64>,
    ei: Vec<f64>,
    c1r: Vec<f64>,
    c1i: Vec<f64>,
    c2r: Vec<f64>,
    c2i: Vec<f64>,
    /// the on-grid samples of a step waiting for the kernel: each one's `s` (the time in the
    /// step of the sample before it) and its output time
    pending: Vec<(f64, f64)>,
}

/// `dz(s + dt) = e dz(s) + c1 + c2 s` for every slot (`dz` real parts then imaginary parts).
/// The arrays are arguments (not fields of one struct) so that the compiler knows they do not
/// overlap and vectorises the loop.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn advance_kernel(dz: &mut [f64], er: &[f64], ei: &[f64], c1r: &[f64], c1i: &[f64], c2r: &[f64], c2i: &[f64], sp: f64) {
    let ns = er.len();
    let (zr, zi) = dz.split_at_mut(ns);
    let (zi, ei, c1r, c1i, c2r, c2i) = (&mut zi[..ns], &ei[..ns], &c1r[..ns], &c1i[..ns], &c2r[..ns], &c2i[..ns]);
    let zr = &mut zr[..ns];
    for k in 0..ns {
        let (a, b) = (zr[k], zi[k]);
        zr[k] = er[k] * a - ei[k] * b + c1r[k] + c2r[k] * sp;
        zi[k] = er[k] * b + ei[k] * a + c1i[k] + c2i[k] * sp;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn advance_avx2(
    dz: &mut [f64],
    er: &[f64],
    ei: &[f64],
    c1r: &[f64],
    c1i: &[f64],
    c2r: &[f64],
    c2i: &[f64],
    sp: f64,
) {
    advance_kernel(dz, er, ei, c1r, c1i, c2r, c2i, sp);
}

/// Slots rounded up to whole lanes of four.
fn padded(ns: usize) -> usize {
    ns.div_ceil(4) * 4
}

/// [`advance_kernel`] on whole lanes (`k = [er, ei, c1r, c1i, c2r, c2i]`, each `np` long, `dz`
/// `2 np`) fused with the dot products of the new increments with four rows (each `2 np`): the
/// increments stay in registers between the two. The lanes from `pair_lanes` on hold real modes
/// (every imaginary part zero, in `k`, `dz` and the rows): only their real parts are advanced,
/// with the same operations on them, so the same values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn advance_dot_avx2<const R: usize>(
    dz: &mut [f64],
    k: [&[f64]; 6],
    sp: f64,
    rows: [&[f64]; R],
    pair_lanes: usize,
) -> [f64; R] {
    let mut out = [0.0; R];
    // SAFETY: the caller's (AVX2 and FMA)
    unsafe { advance_dot_many_avx2(dz, k, &[(sp, 0.0)], rows, pair_lanes, |_, v| out = v) };
    out
}

/// [`advance_dot_avx2`] for consecutive samples, `steps` each the `s` of its advance (and a
/// value handed on to `sink` with the dot products): the checks and the pointers are set up
/// once for all of them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn advance_dot_many_avx2<const R: usize, F: FnMut(f64, [f64; R])>(
    dz: &mut [f64],
    k: [&[f64]; 6],
    steps: &[(f64, f64)],
    rows: [&[f64]; R],
    pair_lanes: usize,
    mut sink: F,
) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_fmadd_pd, _mm256_fmsub_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd,
        _mm256_setzero_pd, _mm256_storeu_pd,
    };
    let np = k[0].len();
    assert!(
        np % 4 == 0 && dz.len() == 2 * np && k.iter().all(|v| v.len() == np) && rows.iter().all(|r| r.len() == 2 * np)
    );
    let pair_lanes = pair_lanes.min(np / 4);
    let (zp, kp) = (dz.as_mut_ptr(), k.map(|v| v.as_ptr()));
    let rp = rows.map(|r| r.as_ptr());
    for &(sp, tag) in steps {
        let spv = _mm256_set1_pd(sp);
        let mut acc = [_mm256_setzero_pd(); R];
        for l in 0..pair_lanes {
            let c = 4 * l;
            // SAFETY: c + 4 <= np, and every array is np (dz and the rows 2 np) long (asserted)
            unsafe {
                let (zr, zi) = (_mm256_loadu_pd(zp.add(c)), _mm256_loadu_pd(zp.add(np + c)));
                let (er, ei) = (_mm256_loadu_pd(kp[0].add(c)), _mm256_loadu_pd(kp[1].add(c)));
                let (c1r, c1i) = (_mm256_loadu_pd(kp[2].add(c)), _mm256_loadu_pd(kp[3].add(c)));
                let (c2r, c2i) = (_mm256_loadu_pd(kp[4].add(c)), _mm256_loadu_pd(kp[5].add(c)));
                let nr = _mm256_fmadd_pd(c2r, spv, _mm256_add_pd(_mm256_fmsub_pd(er, zr, _mm256_mul_pd(ei, zi)), c1r));
                let ni = _mm256_fmadd_pd(c2i, spv, _mm256_add_pd(_mm256_fmadd_pd(er, zi, _mm256_mul_pd(ei, zr)), c1i));
                _mm256_storeu_pd(zp.add(c), nr);
                _mm256_storeu_pd(zp.add(np + c), ni);
                for (a, r) in acc.iter_mut().zip(&rp) {
                    *a = _mm256_fmadd_pd(_mm256_loadu_pd(r.add(c)), nr, *a);
                    *a = _mm256_fmadd_pd(_mm256_loadu_pd(r.add(np + c)), ni, *a);
                }
            }
        }
        for l in pair_lanes..np / 4 {
            let c = 4 * l;
            // SAFETY: as above
            unsafe {
                // er zr - ei zi with ei zi = 0: the fused difference is the rounded product
                let (zr, er) = (_mm256_loadu_pd(zp.add(c)), _mm256_loadu_pd(kp[0].add(c)));
                let (c1r, c2r) = (_mm256_loadu_pd(kp[2].add(c)), _mm256_loadu_pd(kp[4].add(c)));
                let nr = _mm256_fmadd_pd(c2r, spv, _mm256_add_pd(_mm256_mul_pd(er, zr), c1r));
                _mm256_storeu_pd(zp.add(c), nr);
                for (a, r) in acc.iter_mut().zip(&rp) {
                    *a = _mm256_fmadd_pd(_mm256_loadu_pd(r.add(c)), nr, *a);
                }
            }
        }
        let mut out = [0.0; R];
        for (o, a) in out.iter_mut().zip(&acc) {
            let mut l = [0.0f64; 4];
            // SAFETY: four lanes into four f64
            unsafe { _mm256_storeu_pd(l.as_mut_ptr(), *a) };
            *o = (l[0] + l[1]) + (l[2] + l[3]);
        }
        sink(tag, out);
    }
}

impl SampleCache {
    /// Whether the sample at `tau` of step `step` (`ns` slots) is one output spacing `dt` after
    /// the cached one: if so its time `tau` is taken, and the cached sample's returned.
    #[inline]
    fn step_to(&mut self, step: u64, ns: usize, tau: f64, dt: f64) -> Option<f64> {
        let on_grid = self.step == step && self.ns == ns && (tau - self.tau - dt).abs() <= 1e-9 * dt;
        on_grid.then(|| std::mem::replace(&mut self.tau, tau))
    }

    /// One output spacing on from the sample at `sp` (on CPUs with AVX2 and FMA in a variant
    /// compiled for them).
    fn advance(&mut self, sp: f64) {
        let SampleCache { dz, er, ei, c1r, c1i, c2r, c2i, .. } = self;
        #[cfg(target_arch = "x86_64")]
        if simd::Fma::detect().is_some() {
            // SAFETY: the CPU has AVX2 and FMA (checked just above)
            return unsafe { advance_avx2(dz, er, ei, c1r, c1i, c2r, c2i, sp) };
        }
        advance_kernel(dz, er, ei, c1r, c1i, c2r, c2i, sp);
    }

    /// The states `idx` of the sample into `out`: `y` (the step's start) plus the increments'
    /// dot products with the rows of `P` (four rows at a time on CPUs with AVX2 and FMA).
    fn project(&self, d: &Decomp, y: &[f64], idx: &[usize], out: &mut [f64]) {
        let n2 = self.dz.len();
        let dz = &self.dz[..];
        let row = |i: usize| &d.p_slot[i * n2..(i + 1) * n2];
        if let (Some(fma), Some(&last)) = (simd::Fma::detect(), idx.last()) {
            let at = |k: usize| idx.get(k).copied().unwrap_or(last);
            for k in (0..idx.len()).step_by(4) {
                let v = simd::dot_rows4(fma, [row(at(k)), row(at(k + 1)), row(at(k + 2)), row(at(k + 3))], dz);
                for (&i, vi) in idx[k..(k + 4).min(idx.len())].iter().zip(v) {
                    out[i] = y[i] + vi;
                }
            }
            return;
        }
        for &i in idx {
            out[i] = y[i] + dot(row(i), dz);
        }
    }

    /// Room for `ns` slots, the padding zeroed.
    fn resize(&mut self, ns: usize) {
        let np = padded(ns);
        (self.ns, self.np) = (ns, np);
        self.dz.resize(2 * np, 0.0);
        for v in [&mut self.er, &mut self.ei, &mut self.c1r, &mut self.c1i, &mut self.c2r, &mut self.c2i] {
            v.resize(np, 0.0);
            v[ns..].fill(0.0);
        }
        self.dz[ns..np].fill(0.0);
        self.dz[np + ns..].fill(0.0);
    }

    /// [`Self::advance`] then [`Self::project`] in one pass over the slots (on CPUs with AVX2
    /// and FMA, for at most four states; false, doing nothing, otherwise).
    fn advance_project(&mut self, d: &Decomp, sp: f64, y: &[f64], idx: &[usize], out: &mut [f64]) -> bool {
        #[cfg(target_arch = "x86_64")]
        if let (Some(_), Some(&last), true) = (simd::Fma::detect(), idx.last(), idx.len() <= 4) {
            let n2 = 2 * self.np;
            let row = |k: usize| &d.p_slot[idx.get(k).copied().unwrap_or(last) * n2..][..n2];
            let SampleCache { dz, er, ei, c1r, c1i, c2r, c2i, .. } = self;
            // SAFETY: the CPU has AVX2 and FMA (checked just above)
            let v = unsafe {
                advance_dot_avx2(dz, [er, ei, c1r, c1i, c2r, c2i], sp, [row(0), row(1), row(2), row(3)], d.pair_lanes)
            };
            for (&i, vi) in idx.iter().zip(v) {
                out[i] = y[i] + vi;
            }
            return true;
        }
        let _ = (d, sp, y, idx, out);
        false
    }
}

pub(super) struct Expo {
    n: usize,
    cache: HashMap<Modes, Option<Rc<Decomp>>>,
    cur: Option<Rc<Decomp>>,
    /// the steps of a combination without a trusted basis, and of a run given up on
    rk: Rk<Dp5>,
    given_up: bool,
    /// the present step is short against every mode ([`SHORT_BELOW`]): DOPRI5 takes it
    short: bool,
    short_steps: u64,
    /// the largest spectral radius of the bases made so far
    rho_seen: f64,
    h: f64,
    hmax: f64,
    dt_out: f64,
    rtol: f64,
    abs: Vec<f64>,
    rel: Vec<f64>,
    has_backlash: bool,
    // the last trial step
    h_used: f64,
    step_id: u64,
    w0: Vec<f64>,
    g0: Vec<f64>,
    dg: Vec<f64>,
    wa: Vec<f64>,
    w1: Vec<f64>,
    ya: Vec<f64>,
    ynew: Vec<f64>,
    f0: Vec<f64>,
    fa: Vec<f64>,
    tmp: Vec<f64>,
    samples: RefCell<SampleCache>,
    /// modal coordinates of a sample
    scratch: RefCell<Vec<f64>>,
    /// the exponentials of a step, a sample or a probe
    exps: RefCell<Exps>,
    /// the key of an event function's row, built for a lookup
    key: RefCell<Vec<(usize, u64)>>,
    probes: RefCell<Probes>,
    /// a modal step's `phi2` per slot
    ends: Vec<C64>,
    last_rejected: bool,
    rejected: u64,
    decompositions: u64,
    changes: u64,
    /// the modal remainder at the start of the last accepted step and that step's length, on
    /// the basis `g_prev_basis` (for the second-order error estimate: [`Expo::curvature_error`])
    g_prev: Vec<f64>,
    h_prev: f64,
    g_prev_basis: Option<Rc<Decomp>>,
    /// the modal error estimate of the trial step (scratch)
    e_w: Vec<f64>,
    /// `f` and the modal remainder at the trial step's end, computed with the curvature
    /// estimate (`end_ready`): the next step's start when the step is accepted on this basis
    f_new: Vec<f64>,
    g_new: Vec<f64>,
    end_ready: bool,
    /// `w0`, `g0` and `f0` are those of the present step's start (else made by the next trial)
    start_ready: bool,
}

/// A square matrix kept row-major (for its rows) and, for its products on CPUs with AVX2 and
/// FMA, column-major with the rows padded to a multiple of four.
#[derive(Debug)]
struct Dense {
    n: usize,
    rows: Vec<f64>,
    /// column `j` is `cols[ld j .. ld (j + 1)]`, zero below row `n`
    cols: Vec<f64>,
    ld: usize,
}

impl Dense {
    fn new(n: usize, rows: Vec<f64>) -> Self {
        let ld = n.div_ceil(4) * 4;
        let mut cols = vec![0.0; ld * n];
        for r in 0..n {
            for c in 0..n {
                cols[c * ld + r] = rows[r * n + c];
            }
        }
        Dense { n, rows, cols, ld }
    }

    /// Row `r`.
    fn row(&self, r: usize) -> &[f64] {
        &self.rows[r * self.n..(r + 1) * self.n]
    }

    /// `out = M x`: on CPUs with AVX2 and FMA by columns in fused lanes
    /// ([`simd::strided_product`], each row a chain over the columns in order), else one
    /// [`dot`] per row.
    fn mul(&self, x: &[f64], out: &mut [f64]) {
        let out = &mut out[..self.n];
        if let Some(fma) = simd::Fma::detect() {
            return simd::strided_product(fma, self.ld, &self.cols, &x[..self.n], out);
        }
        for (r, o) in out.iter_mut().enumerate() {
            *o = dot(self.row(r), x);
        }
    }
}

/// A dot product in four interleaved sums (it vectorises).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for j in 0..4 {
            acc[j] += x[j] * y[j];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `1 / (j + 2)!`: the Taylor coefficients of `phi2`.
const PHI2_COEF: [f64; 14] = {
    let mut c = [0.0; 14];
    let (mut j, mut f) = (0, 2.0);
    while j < 14 {
        c[j] = 1.0 / f;
        f *= (j + 3) as f64;
        j += 1;
    }
    c
};

/// `(e^{lam tau}, tau phi1(lam tau), tau^2 phi2(lam tau))` by their series: for `|lam tau|`
/// below [`SERIES_BELOW`], where the closed forms cancel. `phi2 = sum z^j / (j + 2)!` by Horner
/// to the term `z^K` whose successor is below 1e-16 of it, then `phi1 = 1 + z phi2` and
/// `e = 1 + z phi1` (no cancellation for `|z| < 1`).
#[inline]
fn phis_series(lam: C64, tau: f64, z_abs: f64) -> (C64, C64, C64) {
    let z = lam * tau;
    let k = if z_abs < 0.01 {
        5
    } else if z_abs < 0.1 {
        8
    } else {
        13
    };
    let mut p2 = C64::new(PHI2_COEF[k], 0.0);
    for &c in PHI2_COEF[..k].iter().rev() {
        p2 = p2 * z + c;
    }
    let p1 = z * p2 + 1.0;
    let e = z * p1 + 1.0;
    (e, p1 * tau, p2 * (tau * tau))
}

/// The closed forms from `e = e^{lam tau}` and `inv = 1 / lam` (for `|lam tau|` at least
/// [`SERIES_BELOW`]: the cancellation costs `eps / |lam tau|` relative).
#[inline]
fn phis_from(inv: C64, tau: f64, e: C64) -> (C64, C64, C64) {
    let p1 = (e - 1.0) * inv;
    let p2 = (p1 - tau) * inv;
    (e, p1, p2)
}

/// [`phis`] given `e = e^{lam tau}` (computed with the other slots' by [`Exps::at`]).
#[inline]
fn phis_e(s: &Slot, tau: f64, e: C64) -> (C64, C64, C64) {
    let z_abs = s.lam_abs * tau;
    if z_abs < SERIES_BELOW {
        phis_series(s.lam, tau, z_abs)
    } else {
        phis_from(s.inv, tau, e)
    }
}

/// Both: the series below [`SERIES_BELOW`], else the closed forms on `e^{lam tau}` (of a real
/// eigenvalue, a real exponential: no sine and cosine of zero).
#[inline]
fn phis(s: &Slot, tau: f64) -> (C64, C64, C64) {
    let e = if s.pair { (s.lam * tau).exp() } else { C64::new((s.lam.re * tau).exp(), 0.0) };
    phis_e(s, tau, e)
}

impl Decomp {
    /// The complex coordinate of slot `s` of the real modal vector `w`.
    #[inline]
    fn get(&self, s: &Slot, w: &[f64]) -> C64 {
        if s.pair {
            C64::new(w[s.col], -w[s.col + 1])
        } else {
            C64::new(w[s.col], 0.0)
        }
    }

    #[inline]
    fn set(s: &Slot, z: C64, w: &mut [f64]) {
        w[s.col] = z.re;
        if s.pair {
            w[s.col + 1] = -z.im;
        }
    }

    /// `out = P^-1 f - B w` (the remainder in modal coordinates).
    fn remainder(&self, f: &[f64], w: &[f64], out: &mut [f64]) {
        self.pinv.mul(f, out);
        for s in &self.slots {
            let g = self.get(s, out) - s.lam * self.get(s, w);
            Self::set(s, g, out);
        }
    }
}

/// Parlett-Reinsch balancing (powers of two): `d` with `D^-1 J D` of comparable row and column
/// norms, for an accurate eigenbasis.
fn balance(j: &DMatrix<f64>) -> Vec<f64> {
    let n = j.nrows();
    let mut d = vec![1.0; n];
    let mut a = j.clone();
    for _ in 0..100 {
        let mut done = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for k in 0..n {
                if k != i {
                    c += a[(k, i)].abs();
                    r += a[(i, k)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let (mut c2, mut r2) = (c, r);
            while c2 < r2 / 2.0 {
                c2 *= 2.0;
                r2 /= 2.0;
                f *= 2.0;
            }
            while c2 >= r2 * 2.0 {
                c2 /= 2.0;
                r2 *= 2.0;
                f /= 2.0;
            }
            if (c2 + r2) < 0.95 * s {
                done = false;
                d[i] *= f;
                for k in 0..n {
                    a[(i, k)] /= f;
                    a[(k, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
    d
}

/// The complex Schur form `J = Q T Q^H` (`T` upper triangular) from the real one: each 2x2 block
/// of the quasi-triangular factor is triangularised by a unitary rotation onto its eigenvector
/// (a fraction of the cost of the complex QR iteration on `J` itself).
fn complex_schur(j: DMatrix<f64>, norm: f64) -> Option<(DMatrix<C64>, DMatrix<C64>)> {
    let n = j.nrows();
    let (q, t) = nalgebra::Schur::try_new(j, f64::EPSILON, 100 * n.max(10))?.unpack();
    let mut q = q.map(|v| C64::new(v, 0.0));
    let mut t = t.map(|v| C64::new(v, 0.0));
    let mut k = 0;
    while k + 1 < n {
        if t[(k + 1, k)].norm() <= 1e-14 * norm {
            t[(k + 1, k)] = C64::new(0.0, 0.0);
            k += 1;
            continue;
        }
        let (a, b, c, d) = (t[(k, k)], t[(k, k + 1)], t[(k + 1, k)], t[(k + 1, k + 1)]);
        let (half, det) = ((a + d) * 0.5, a * d - b * c);
        let lam = half + (half * half - det).sqrt();
        // an eigenvector of the block, from whichever row gives the longer one
        let (v1, v2) = {
            let (x, y) = (b, lam - a);
            let (u, w) = (lam - d, c);
            if x.norm_sqr() + y.norm_sqr() >= u.norm_sqr() + w.norm_sqr() {
                (x, y)
            } else {
                (u, w)
            }
        };
        let nv = (v1.norm_sqr() + v2.norm_sqr()).sqrt();
        if !(nv > 0.0) || !nv.is_finite() {
            return None;
        }
        let (g11, g21) = (v1 / nv, v2 / nv);
        // G = [[g11, -conj(g21)], [g21, conj(g11)]], unitary; T <- G^H T G, Q <- Q G
        let (g12, g22) = (-g21.conj(), g11.conj());
        for col in 0..n {
            let (x, y) = (t[(k, col)], t[(k + 1, col)]);
            t[(k, col)] = g11.conj() * x + g21.conj() * y;
            t[(k + 1, col)] = g12.conj() * x + g22.conj() * y;
        }
        for row in 0..n {
            let (x, y) = (t[(row, k)], t[(row, k + 1)]);
            t[(row, k)] = x * g11 + y * g21;
            t[(row, k + 1)] = x * g12 + y * g22;
            let (x, y) = (q[(row, k)], q[(row, k + 1)]);
            q[(row, k)] = x * g11 + y * g21;
            q[(row, k + 1)] = x * g12 + y * g22;
        }
        if t[(k + 1, k)].norm() > 1e-10 * norm {
            return None;
        }
        t[(k + 1, k)] = C64::new(0.0, 0.0);
        k += 2;
    }
    Some((q, t))
}

/// The real modal basis of `j`, or None where it cannot be trusted.
fn decompose(j: &DMatrix<f64>, dt_out: f64) -> Option<Decomp> {
    let n = j.nrows();
    if !j.iter().all(|v| v.is_finite()) {
        return None;
    }
    let d = balance(j);
    let jb = DMatrix::from_fn(n, n, |r, c| j[(r, c)] * d[c] / d[r]);
    let norm = jb.norm().max(f64::MIN_POSITIVE);
    let (q, t) = complex_schur(jb.clone(), norm)?;
    for r in 0..n {
        for c in 0..r {
            if t[(r, c)].norm_sqr() > (1e-12 * norm).powi(2) {
                return None;
            }
        }
    }
    // eigenvectors of the triangular factor by back substitution (LAPACK's trevc: a vanishing
    // denominator, a repeated eigenvalue, is raised to eps |J|)
    let small = 1e-14 * norm;
    let mut x = DMatrix::<C64>::zeros(n, n);
    for k in 0..n {
        let lk = t[(k, k)];
        x[(k, k)] = C64::new(1.0, 0.0);
        for i in (0..k).rev() {
            let mut s = C64::new(0.0, 0.0);
            for jj in i + 1..=k {
                s += t[(i, jj)] * x[(jj, k)];
            }
            let mut den = t[(i, i)] - lk;
            if den.norm_sqr() < small * small {
                den = C64::new(small, 0.0);
            }
            x[(i, k)] = -s / den;
        }
    }
    // V = Q X in real products (nalgebra's complex product is generic scalar code, ten times
    // the cost of four real ones through its matrix-multiply kernel)
    let v = {
        let (qr, qi) = (q.map(|z| z.re), q.map(|z| z.im));
        let (xr, xi) = (x.map(|z| z.re), x.map(|z| z.im));
        let vr = &qr * &xr - &qi * &xi;
        let vi = &qr * &xi + &qi * &xr;
        DMatrix::from_fn(n, n, |r, c| C64::new(vr[(r, c)], vi[(r, c)]))
    };
    // the real basis: a real eigenvalue's vector, or a pair's real and imaginary parts
    let tol_im = 1e-10 * norm;
    let mut p = DMatrix::<f64>::zeros(n, n);
    let mut slots = vec![];
    let mut col = 0;
    let (mut n_pos, mut n_neg) = (0, 0);
    for k in 0..n {
        let lam = t[(k, k)];
        let vk = v.column(k);
        if lam.im > tol_im {
            n_pos += 1;
            if col + 2 > n {
                return None;
            }
            let nr = vk.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
            for r in 0..n {
                p[(r, col)] = vk[r].re / nr;
                p[(r, col + 1)] = vk[r].im / nr;
            }
            slots.push(Slot::new(col, true, lam));
            col += 2;
        } else if lam.im < -tol_im {
            n_neg += 1;
        } else {
            if col + 1 > n {
                return None;
            }
            // the phase that makes the vector real
            let big = vk.iter().copied().max_by(|a, b| a.norm_sqr().total_cmp(&b.norm_sqr()))?;
            let ph = big.conj() / big.norm().max(f64::MIN_POSITIVE);
            let re: Vec<f64> = vk.iter().map(|z| (z * ph).re).collect();
            let nr = re.iter().map(|v| v * v).sum::<f64>().sqrt();
            if nr == 0.0 || !nr.is_finite() {
                return None;
            }
            for r in 0..n {
                p[(r, col)] = re[r] / nr;
            }
            slots.push(Slot::new(col, false, C64::new(lam.re, 0.0)));
            col += 1;
        }
    }
    if n_pos != n_neg || col != n {
        return None;
    }
    // the pairs first (each slot keeps its columns of P)
    slots.sort_by_key(|s| !s.pair);
    // J P = P B, to the residual limit
    let jp = &jb * &p;
    let mut res = 0.0;
    for s in &slots {
        for r in 0..n {
            let (a, b) = (s.lam.re, s.lam.im);
            if s.pair {
                let (vr, vi) = (p[(r, s.col)], p[(r, s.col + 1)]);
                // J vr = a vr - b vi, J vi = b vr + a vi
                res += (jp[(r, s.col)] - (a * vr - b * vi)).powi(2);
                res += (jp[(r, s.col + 1)] - (b * vr + a * vi)).powi(2);
            } else {
                res += (jp[(r, s.col)] - a * p[(r, s.col)]).powi(2);
            }
        }
    }
    if !(res.sqrt() <= MAX_RESIDUAL * norm * (n as f64).sqrt()) {
        return None;
    }
    let pinv = p.clone().lu().try_inverse()?;
    let cond = p.column_iter().map(|c| c.lp_norm(1)).fold(0.0, f64::max)
        * pinv.column_iter().map(|c| c.lp_norm(1)).fold(0.0, f64::max);
    if !(cond <= MAX_CONDITION) {
        return None;
    }
    // back to the unbalanced coordinates: P = D Pb, P^-1 = Pb^-1 D^-1
    let p_rows: Vec<f64> = (0..n).flat_map(|r| (0..n).map(move |c| (r, c))).map(|(r, c)| d[r] * p[(r, c)]).collect();
    let pinv_rows: Vec<f64> =
        (0..n).flat_map(|r| (0..n).map(move |c| (r, c))).map(|(r, c)| pinv[(r, c)] / d[c]).collect();
    let grid = slots.iter().map(|s| phis(s, dt_out)).collect();
    let max_freq = slots.iter().map(|s| s.lam.im.abs()).fold(0.0, f64::max);
    let rho = slots.iter().map(|s| s.lam_abs).fold(0.0, f64::max);
    let np = padded(slots.len());
    let mut p_slot = vec![0.0; n * 2 * np];
    for i in 0..n {
        for (k, s) in slots.iter().enumerate() {
            p_slot[i * 2 * np + k] = p_rows[i * n + s.col];
            if s.pair {
                // w[col + 1] = -Im z
                p_slot[i * 2 * np + np + k] = -p_rows[i * n + s.col + 1];
            }
        }
    }
    let (lam_re, lam_im) = (slots.iter().map(|s| s.lam.re).collect(), slots.iter().map(|s| s.lam.im).collect());
    let pair_lanes = slots.iter().filter(|s| s.pair).count().div_ceil(4);
    Some(Decomp {
        p: Dense::new(n, p_rows),
        pinv: Dense::new(n, pinv_rows),
        slots,
        grid,
        max_freq,
        rho,
        p_slot,
        rows: RefCell::default(),
        slot_rows: RefCell::default(),
        lam_re,
        lam_im,
        pair_lanes,
    })
}

impl Expo {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        n: usize,
        h0: f64,
        hmax: f64,
        dt_out: f64,
        rtol: f64,
        abs: Vec<f64>,
        rel: Vec<f64>,
        has_backlash: bool,
    ) -> Self {
        let rk = Rk::<Dp5>::new(n, h0, hmax, rtol, abs.clone(), rel.clone());
        Expo {
            n,
            cache: HashMap::default(),
            cur: None,
            rk,
            given_up: false,
            short: false,
            short_steps: 0,
            rho_seen: 0.0,
            h: h0,
            hmax,
            dt_out,
            rtol,
            abs,
            rel,
            has_backlash,
            h_used: h0,
            step_id: 0,
            w0: vec![0.0; n],
            g0: vec![0.0; n],
            dg: vec![0.0; n],
            wa: vec![0.0; n],
            w1: vec![0.0; n],
            ya: vec![0.0; n],
            ynew: vec![0.0; n],
            f0: vec![0.0; n],
            fa: vec![0.0; n],
            tmp: vec![0.0; n],
            samples: RefCell::new(SampleCache::default()),
            scratch: RefCell::new(vec![0.0; n]),
            exps: RefCell::default(),
            key: RefCell::new(vec![]),
            probes: RefCell::new(Probes { theta: [f64::NAN; 4], ..Default::default() }),
            ends: vec![],
            last_rejected: false,
            rejected: 0,
            decompositions: 0,
            changes: 0,
            g_prev: vec![0.0; n],
            h_prev: 0.0,
            g_prev_basis: None,
            e_w: vec![0.0; n],
            f_new: vec![0.0; n],
            g_new: vec![0.0; n],
            end_ready: false,
            start_ready: false,
        }
    }

    /// The Jacobian at `(t, y)` with the modes held, by central differences (exact for the
    /// linear and the quadratic terms, which are all the equations hold but for drag laws and a
    /// saturated voltage).
    fn jacobian(&self, dy: &mut Dynamics, t: f64, y: &[f64]) -> DMatrix<f64> {
        let n = self.n;
        let mut j = DMatrix::<f64>::zeros(n, n);
        let mut yp = y.to_vec();
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        for c in 0..n {
            let d = 1e-6 * y[c].abs().max(1e3 * self.abs[c]);
            yp[c] = y[c] + d;
            dy.rhs(t, &yp, &mut fp);
            yp[c] = y[c] - d;
            dy.rhs(t, &yp, &mut fm);
            yp[c] = y[c];
            for r in 0..n {
                j[(r, c)] = (fp[r] - fm[r]) / (2.0 * d);
            }
        }
        j
    }

    /// The largest step the current basis allows (with backlash: below half a period over pi
    /// of the fastest mode).
    fn hcap(&self) -> f64 {
        match &self.cur {
            Some(d) if self.has_backlash && d.max_freq > 0.0 => self.hmax.min(0.5 / d.max_freq),
            _ => self.hmax,
        }
    }

    /// The modal coordinates at `tau` in the last trial step into `w`.
    fn modal_at(&self, d: &Decomp, tau: f64, w: &mut [f64]) {
        let inv_h = 1.0 / self.h_used;
        let mut exps = self.exps.borrow_mut();
        let ex = exps.at(d, tau);
        for (k, s) in d.slots.iter().enumerate() {
            let (e, p1, p2) = phis_e(s, tau, ex.e(k));
            let z = e * d.get(s, &self.w0) + p1 * d.get(s, &self.g0) + p2 * inv_h * d.get(s, &self.dg);
            Decomp::set(s, z, w);
        }
    }

    /// The states `idx` at `tau` in the last trial step into `out` (`y` the step's start). A
    /// sample one output spacing after the last is advanced from it exactly, the remainder being
    /// linear in time over the step: `z(s + dt) = e z(s) + dt phi1 (g0 + g' s) + dt^2 phi2 g'`,
    /// two complex multiply-adds per mode, in split arrays that vectorise.
    fn sample_some(&self, d: &Decomp, tau: f64, y: &[f64], idx: &[usize], out: &mut [f64]) {
        self.sample_some_in(&mut self.samples.borrow_mut(), d, tau, y, idx, out);
    }

    /// [`Self::sample_some`] with the sample cache `c` borrowed by the caller.
    fn sample_some_in(&self, c: &mut SampleCache, d: &Decomp, tau: f64, y: &[f64], idx: &[usize], out: &mut [f64]) {
        let ns = d.slots.len();
        if let Some(sp) = c.step_to(self.step_id, ns, tau, self.dt_out) {
            if c.advance_project(d, sp, y, idx, out) {
                return;
            }
            c.advance(sp);
        } else {
            // a new step: its first sample in closed form, and its constants (for the
            // increment: dz(s + dt) = e dz(s) + (e - 1) z0 + c1 + c2 s)
            c.resize(ns);
            let inv_h = 1.0 / self.h_used;
            let mut exps = self.exps.borrow_mut();
            let ex = exps.at(d, tau);
            for (k, s) in d.slots.iter().enumerate() {
                let (g0, z0) = (d.get(s, &self.g0), d.get(s, &self.w0));
                let slope = d.get(s, &self.dg) * inv_h;
                let (e, p1, p2) = phis_e(s, tau, ex.e(k));
                let dz = (e - 1.0) * z0 + p1 * g0 + p2 * slope;
                let (ge, ga, gb) = d.grid[k];
                let (c1, c2) = ((ge - 1.0) * z0 + ga * g0 + gb * slope, ga * slope);
                let np = c.np;
                (c.dz[k], c.dz[np + k]) = (dz.re, dz.im);
                (c.er[k], c.ei[k], c.c1r[k], c.c1i[k], c.c2r[k], c.c2i[k]) = (ge.re, ge.im, c1.re, c1.im, c2.re, c2.im);
            }
            c.step = self.step_id;
        }
        c.tau = tau;
        c.project(d, y, idx, out);
    }

    /// `f` of the modal coordinates at `theta` in the last trial step. The root finder
    /// evaluates every passed event function at the same few times (the step's ends, the root
    /// found so far) and the cut step is interpolated at the last of them: the last four are
    /// remembered, and the ends are known.
    fn with_modal<R>(&self, d: &Decomp, th: f64, f: impl FnOnce(&[f64]) -> R) -> R {
        if th == 0.0 {
            return f(&self.w0);
        }
        if th == 1.0 {
            return f(&self.w1);
        }
        let mut memo = self.probes.borrow_mut();
        if memo.step != self.step_id {
            memo.step = self.step_id;
            memo.theta = [f64::NAN; 4];
            memo.next = 0;
        }
        let k = match memo.theta.iter().position(|t| *t == th) {
            Some(k) => k,
            None => {
                let k = memo.next;
                memo.next = (k + 1) % 4;
                if memo.w.len() <= k {
                    memo.w.push(vec![0.0; self.n]);
                }
                memo.theta[k] = th;
                self.modal_at(d, th * self.h_used, &mut memo.w[k]);
                k
            }
        };
        f(&memo.w[k])
    }

    fn try_modal(&mut self, dy: &mut Dynamics, t: f64, y: &[f64], h: f64, limited: bool) -> bool {
        let d = self.cur.clone().expect("a modal step has a basis");
        let n = self.n;
        self.end_ready = false;
        if !self.start_ready {
            dy.rhs(t, y, &mut self.f0);
            d.pinv.mul(y, &mut self.w0);
            d.remainder(&self.f0, &self.w0, &mut self.g0);
            self.start_ready = true;
        }
        // predictor (exponential Euler) and its end coefficients
        let mut ends = std::mem::take(&mut self.ends);
        ends.clear();
        let ex = self.exps.get_mut().at(&d, h);
        for (k, s) in d.slots.iter().enumerate() {
            let (e, p1, p2) = phis_e(s, h, ex.e(k));
            let za = e * d.get(s, &self.w0) + p1 * d.get(s, &self.g0);
            Decomp::set(s, za, &mut self.wa);
            ends.push(p2);
        }
        // ya = y + P (wa - w0)
        for i in 0..n {
            self.tmp[i] = self.wa[i] - self.w0[i];
        }
        d.p.mul(&self.tmp, &mut self.ya);
        for i in 0..n {
            self.ya[i] += y[i];
        }
        dy.rhs(t + h, &self.ya, &mut self.fa);
        let mut ga = std::mem::take(&mut self.dg);
        d.remainder(&self.fa, &self.wa, &mut ga);
        for i in 0..n {
            ga[i] -= self.g0[i];
        }
        self.dg = ga;
        // corrector: w1 = wa + h phi2 (ga - g0), and into tmp the increment w1 - w0
        for (s, p2) in d.slots.iter().zip(&ends) {
            let z = d.get(s, &self.wa) + p2 / h * d.get(s, &self.dg);
            Decomp::set(s, z, &mut self.w1);
            Decomp::set(s, z - d.get(s, &self.w0), &mut self.tmp);
        }
        self.ends = ends;
        d.p.mul(&self.tmp, &mut self.ynew);
        for i in 0..n {
            self.ynew[i] += y[i];
        }
        // the error of the step itself where the remainder's curvature is known (the last step
        // was on this basis), else the exponential Euler estimate
        let second = self.curvature_error(dy, &d, t, h);
        for i in 0..n {
            let sc = self.rtol * (self.rel[i] * y[i].abs().max(self.ynew[i].abs()) + self.abs[i]);
            let e = if second { CURVATURE_WEIGHT * self.tmp[i] } else { self.ynew[i] - self.ya[i] };
            self.tmp[i] = e / sc;
        }
        let err = (lane_sum(&self.tmp, |v| v * v) / n as f64).sqrt();
        self.h_used = h;
        self.step_id += 1;
        if !err.is_finite() {
            self.h = h * 0.2;
            self.rejected += 1;
            self.last_rejected = true;
            return false;
        }
        // the exponential Euler estimate is of a first-order method (exponent 1/2), the
        // curvature estimate of the step's own, second-order, error (exponent 1/3)
        let e = err.max(1e-10);
        let fac = (0.9 * e.powf(if second { -1.0 / 3.0 } else { -0.5 })).clamp(0.2, 5.0);
        if err <= 1.0 {
            if !limited || fac < 1.0 {
                let fac = if self.last_rejected { fac.min(1.0) } else { fac };
                self.h = (h * fac).min(self.hcap());
            }
            self.last_rejected = false;
            true
        } else {
            self.rejected += 1;
            self.last_rejected = true;
            self.h = h * fac.min(1.0);
            false
        }
    }

    /// The local error of the trial step from `t` of length `h` on the basis `d`, into `tmp`
    /// (physical coordinates); `false` (nothing written) where the last accepted step was not
    /// on this basis.
    ///
    /// ETD2RK takes the remainder as linear in time over the step, through its value at the
    /// start and at the exponential Euler predictor `a`. Its local error has two parts:
    /// - the linear interpolant's, `F''/2 s (s - h)`, through the modal kernel:
    ///   `int_0^h e^{lam (h - s)} s (s - h) ds = h^3 (2 phi3 - phi2)(lam h)` (`-h^3 / 6` at
    ///   `lam = 0`; of order `h^2 / |lam|` for a fast mode, which filters the remainder).
    ///   `F''` per mode is the change of the remainder's slope from the last step (its two
    ///   starts) to this one (its start and its end), over the distance of their midpoints;
    /// - the predictor's, `h phi2 (F(a) - F(y(h)))`, with `F(y(h))` taken at the step's end.
    ///
    /// The remainder at the end is the next step's start (kept in `f_new`, `g_new`), so on a
    /// run of accepted steps on one basis the estimate costs no right-hand side. Where the
    /// remainder is linear in time and state (constant forcing, a linear model) the estimate
    /// is zero, as the step's error is.
    fn curvature_error(&mut self, dy: &mut Dynamics, d: &Rc<Decomp>, t: f64, h: f64) -> bool {
        if !self.g_prev_basis.as_ref().is_some_and(|b| Rc::ptr_eq(b, d)) {
            return false;
        }
        dy.rhs(t + h, &self.ynew, &mut self.f_new);
        d.remainder(&self.f_new, &self.w1, &mut self.g_new);
        self.end_ready = true;
        let hp = self.h_prev;
        let c = 1.0 / (h + hp);
        let (h2, inv_h) = (h * h, 1.0 / h);
        for (k, s) in d.slots.iter().enumerate() {
            let g0 = d.get(s, &self.g0);
            let g_end = d.get(s, &self.g_new);
            let ga = g0 + d.get(s, &self.dg);
            let slope = (g_end - g0) * inv_h;
            let slope_prev = (g0 - d.get(s, &self.g_prev)) / hp;
            // F'' / 2
            let half_f2 = (slope - slope_prev) * c;
            let p2 = self.ends[k];
            let z = s.lam * h;
            // h^3 phi3(z): its series where (p2 - h^2 / 2) / lam cancels
            let p3 = if s.lam_abs * h < 0.05 {
                (((z / 720.0 + 1.0 / 120.0) * z + 1.0 / 24.0) * z + 1.0 / 6.0) * (h2 * h)
            } else {
                (p2 - 0.5 * h2) * s.inv
            };
            let q = p3 * 2.0 - p2 * h;
            Decomp::set(s, q * half_f2 + p2 * inv_h * (ga - g_end), &mut self.e_w);
        }
        d.p.mul(&self.e_w, &mut self.tmp);
        true
    }

    /// [`Stepper::sample_grid`] of `R` recorded states on the basis `d`: an on-grid sample is
    /// one fused pass over the slots ([`advance_dot_avx2`], as [`SampleCache::advance_project`]
    /// computes it), any other [`Self::sample_some`].
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    ///
    /// The `R` rows are those of the states `grid.direct` then of the combinations `grid.lin`
    /// (whose values at the step's start are `lin0`); an off-grid sample interpolates every
    /// state of `idx` and combines them.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn grid_run<const R: usize, const LIN: bool, const ROWS: bool>(
        &self,
        d: &Decomp,
        grid: &Grid<'_>,
        idx: &[usize],
        lin_rows: &[Rc<Vec<f64>>],
        lin0: &[f64],
        ys: &mut [f64],
        sink: &mut dyn FnMut(f64, &[f64]),
        out_rows: &mut Vec<f64>,
    ) {
        let ns = d.slots.len();
        let n2 = 2 * padded(ns);
        let direct = grid.direct;
        let nd = direct.len();
        let rows: [&[f64]; R] =
            std::array::from_fn(|k| if k < nd { &d.p_slot[direct[k] * n2..][..n2] } else { &lin_rows[k - nd][..] });
        let (y, n) = (grid.y, grid.y.len());
        let mut c = self.samples.borrow_mut();
        let mut pending = std::mem::take(&mut c.pending);
        pending.clear();
        // the on-grid samples waiting in `pending` through the kernel, in order
        let flush = |c: &mut SampleCache,
                     pending: &mut Vec<(f64, f64)>,
                     ys: &mut [f64],
                     out_rows: &mut Vec<f64>,
                     sink: &mut dyn FnMut(f64, &[f64])| {
            if pending.is_empty() {
                return;
            }
            let SampleCache { dz, er, ei, c1r, c1i, c2r, c2i, .. } = c;
            let emit = |tk: f64, v: [f64; R]| {
                if ROWS {
                    // the row: the direct states, then the combinations
                    out_rows.extend(std::array::from_fn::<f64, R, _>(|k| {
                        if k < nd {
                            y[direct[k]] + v[k]
                        } else {
                            lin0[k - nd] + v[k]
                        }
                    }));
                    return;
                }
                for (&i, vi) in direct.iter().zip(v) {
                    ys[i] = y[i] + vi;
                }
                if LIN {
                    for (l, (b, vi)) in lin0.iter().zip(&v[nd..]).enumerate() {
                        ys[n + l] = b + vi;
                    }
                }
                sink(tk, ys);
            };
            // SAFETY: the caller's
            unsafe { advance_dot_many_avx2(dz, [er, ei, c1r, c1i, c2r, c2i], pending, rows, d.pair_lanes, emit) };
            pending.clear();
        };
        for (tk, theta) in grid.times() {
            let tau = theta * self.h_used;
            if let Some(sp) = c.step_to(self.step_id, ns, tau, self.dt_out) {
                pending.push((sp, tk));
            } else {
                // (the samples before it first)
                flush(&mut c, &mut pending, ys, out_rows, sink);
                self.sample_some_in(&mut c, d, tau, y, idx, ys);
                if LIN {
                    for (l, w) in grid.lin.iter().enumerate() {
                        ys[n + l] = combination(w, ys, 0);
                    }
                }
                if ROWS {
                    out_rows.extend(direct.iter().copied().chain(n..n + grid.lin.len()).map(|i| ys[i]));
                } else {
                    sink(tk, ys);
                }
            }
        }
        flush(&mut c, &mut pending, ys, out_rows, sink);
        c.pending = pending;
    }

    /// [`Stepper::sample_grid`] (`ROWS` false: each sample to `sink`) or
    /// [`Stepper::sample_rows`] (`ROWS` true: into `rows`) by [`Self::grid_run`]: false, doing
    /// nothing, off the modal steps, on a CPU without AVX2 and FMA or for more than ten rows.
    ///
    /// The step's samples in one call: the basis, the rows of the recorded states and the CPU's
    /// features are looked up once, and each on-grid sample is one fused pass.
    fn grid_fused<const ROWS: bool>(
        &self,
        grid: &Grid<'_>,
        ys: &mut [f64],
        sink: &mut dyn FnMut(f64, &[f64]),
        rows: &mut Vec<f64>,
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        if let (Some(d), Some(idx), Some(_)) =
            (self.cur.as_ref().filter(|_| self.modal()), grid.idx, simd::Fma::detect())
        {
            // a combination (a force) is one row: its value is one dot product per sample
            let lin_rows: Vec<Rc<Vec<f64>>> = grid.lin.iter().map(|w| self.slot_row(d, w)).collect();
            let lin0: Vec<f64> = grid.lin.iter().map(|w| combination(w, grid.y, 0)).collect();
            let a = (d, grid, idx, &lin_rows[..], &lin0[..]);
            // SAFETY (each): the CPU has AVX2 and FMA (checked above)
            macro_rules! run {
                ($($r:literal)*) => {
                    match (grid.direct.len() + grid.lin.len(), grid.lin.is_empty()) {
                        $(
                            ($r, true) => unsafe { self.grid_run::<$r, false, ROWS>(a.0, a.1, a.2, a.3, a.4, ys, sink, rows) },
                            ($r, false) => unsafe { self.grid_run::<$r, true, ROWS>(a.0, a.1, a.2, a.3, a.4, ys, sink, rows) },
                        )*
                        _ => return false,
                    }
                };
            }
            run!(1 2 3 4 5 6 7 8 9 10);
            return true;
        }
        let _ = (grid, ys, sink, rows);
        false
    }

    /// The row `sum_j c_j P[j, :]` of combination `w` in the layout of `p_slot`, once per basis
    /// and combination.
    fn slot_row(&self, d: &Decomp, w: &[(usize, f64)]) -> Rc<Vec<f64>> {
        let n2 = 2 * padded(d.slots.len());
        self.cached_row(&d.slot_rows, w, n2, |j| &d.p_slot[j * n2..][..n2])
    }

    /// `sum_j c_j row(j)` (`len` long) of the weights `w`, from `cache` or computed into it
    /// (looked up without allocating: the key is built in a kept buffer).
    fn cached_row<'r>(
        &self,
        cache: &RefCell<RowCache>,
        w: &[(usize, f64)],
        len: usize,
        row: impl Fn(usize) -> &'r [f64],
    ) -> Rc<Vec<f64>> {
        let mut key = self.key.borrow_mut();
        key.clear();
        key.extend(w.iter().map(|&(j, c)| (j, c.to_bits())));
        let mut rows = cache.borrow_mut();
        if let Some(r) = rows.get(key.as_slice()) {
            return r.clone();
        }
        let mut out = vec![0.0; len];
        for &(j, c) in w {
            for (o, p) in out.iter_mut().zip(row(j)) {
                *o += c * p;
            }
        }
        let out = Rc::new(out);
        rows.insert(key.clone(), out.clone());
        out
    }

    fn modal(&self) -> bool {
        self.cur.is_some() && !self.given_up && !self.short
    }
}

impl Stepper for Expo {
    fn proposed(&self) -> f64 {
        if self.modal() {
            self.h.min(self.hcap())
        } else {
            self.rk.proposed()
        }
    }
    fn try_step(&mut self, dy: &mut Dynamics, t: f64, y: &[f64], h: f64, limited: bool) -> Result<bool, EmptError> {
        if !self.modal() {
            return self.rk.try_step(dy, t, y, h, limited);
        }
        Ok(self.try_modal(dy, t, y, h, limited))
    }
    fn y_new(&self) -> &[f64] {
        if self.modal() {
            &self.ynew
        } else {
            self.rk.y_new()
        }
    }
    fn interpolate(&self, y: &[f64], th: f64, out: &mut [f64]) {
        let Some(d) = self.cur.as_ref().filter(|_| self.modal()) else {
            return self.rk.interpolate(y, th, out);
        };
        let mut w = self.scratch.borrow_mut();
        // (a step cut at an event is interpolated where the root finder last probed)
        self.with_modal(d, th, |wm| {
            for ((wi, a), b) in w.iter_mut().zip(wm).zip(&self.w0) {
                *wi = a - b;
            }
        });
        d.p.mul(&w, out);
        for (o, yi) in out.iter_mut().zip(y) {
            *o += yi;
        }
    }
    fn interpolate_some(&self, y: &[f64], th: f64, idx: &[usize], out: &mut [f64]) {
        let Some(d) = self.cur.as_ref().filter(|_| self.modal()) else {
            return self.rk.interpolate_some(y, th, idx, out);
        };
        self.sample_some(d, th * self.h_used, y, idx, out);
    }
    fn sample_grid(&self, grid: &Grid<'_>, ys: &mut [f64], sink: &mut dyn FnMut(f64, &[f64])) {
        if !self.grid_fused::<false>(grid, ys, sink, &mut vec![]) {
            super::sample_each(self, grid, ys, sink);
        }
    }
    fn sample_rows(&self, grid: &Grid<'_>, ys: &mut [f64], rows: &mut Vec<f64>) -> bool {
        self.grid_fused::<true>(grid, ys, &mut |_, _| {}, rows)
    }
    fn project(&self, y: &[f64], wts: &[(usize, f64)]) -> Projection {
        let Some(d) = self.cur.as_ref().filter(|_| self.modal()) else {
            return self.rk.project(y, wts);
        };
        // the row sum_j c_j P[j, :], once per basis and combination
        let row = self.cached_row(&d.rows, wts, self.n, |j| d.p.row(j));
        let c = combination(wts, y, 0) - dot(&row, &self.w0);
        Projection::Modal(row, c)
    }
    fn eval_projected(&self, p: &Projection, th: f64) -> f64 {
        let (Projection::Modal(row, c), Some(d)) = (p, self.cur.as_ref().filter(|_| self.modal())) else {
            return self.rk.eval_projected(p, th);
        };
        self.with_modal(d, th, |w| dot(row, w) + c)
    }
    fn accept(&mut self) {
        if self.modal() {
            self.g_prev.copy_from_slice(&self.g0);
            self.h_prev = self.h_used;
            self.g_prev_basis = self.cur.clone();
            if self.end_ready {
                // the step's end is the next one's start (a reset forgets it)
                std::mem::swap(&mut self.f0, &mut self.f_new);
                std::mem::swap(&mut self.g0, &mut self.g_new);
                self.w0.copy_from_slice(&self.w1);
                self.start_ready = true;
            } else {
                self.start_ready = false;
            }
            self.end_ready = false;
        } else {
            self.start_ready = false;
            self.rk.accept();
            if self.short {
                // the next step is the basis's again, from its own step size
                self.short = false;
            }
        }
    }
    fn reset(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]) {
        self.start_ready = false;
        self.end_ready = false;
        self.g_prev_basis = None;
        // (a short step that ended at an event keeps the basis's step size)
        let was_modal = self.modal() || self.short;
        self.short = false;
        // the next event so close that every mode is smooth over the step (two meshes switching
        // a microsecond apart): six right-hand sides of DOPRI5 cost less than the exponentials
        // and the modal event search
        let ahead = |dy: &mut Dynamics| dy.next_switch_time(t, y) - t;
        let mut short = false;
        if !self.given_up {
            self.changes += 1;
            let known = self.cache.get(&dy.modes).cloned();
            self.cur = match known {
                Some(d) => {
                    short = d.as_ref().is_some_and(|d| ahead(dy) * 1.05 * d.rho < SHORT_BELOW);
                    d
                }
                // a combination first met for a short step is not decomposed for it (two in
                // three of the testbed's are met only between two close switches): its
                // spectral radius is taken as RHO_MARGIN times the largest met so far
                None if self.rho_seen > 0.0 && ahead(dy) * 1.05 * RHO_MARGIN * self.rho_seen < SHORT_BELOW => {
                    short = true;
                    None
                }
                None => {
                    if self.decompositions >= MISS_FLOOR && self.decompositions * MISS_RATIO > self.changes {
                        // the combinations do not repeat: DOPRI5 from here on
                        self.given_up = true;
                        None
                    } else {
                        let j = self.jacobian(dy, t, y);
                        self.decompositions += 1;
                        let d = decompose(&j, self.dt_out).map(Rc::new);
                        if let Some(d) = &d {
                            self.rho_seen = self.rho_seen.max(d.rho);
                        }
                        if self.cache.len() >= CACHE_MAX {
                            self.cache.clear();
                        }
                        self.cache.insert(dy.modes.clone(), d.clone());
                        d
                    }
                }
            };
        }
        if short {
            // (without a basis for the combination, the steps after this one are DOPRI5's too,
            // until the next event)
            self.short = true;
            self.short_steps += 1;
            if was_modal {
                self.rk.set_h(self.h);
            }
            self.rk.reset(dy, t, y);
        } else if self.modal() {
            if !was_modal {
                self.h = self.rk.proposed();
            }
        } else {
            if was_modal {
                self.rk.set_h(self.h);
            }
            self.rk.reset(dy, t, y);
        }
    }
    fn stats(&self, s: &mut Stats) {
        self.rk.stats(s);
        s.rejected += self.rejected;
        s.jacobians = self.decompositions;
        s.factorizations = self.decompositions;
        s.short_steps = self.short_steps;
    }
    fn ends_past_next_switch(&self) -> bool {
        self.modal() || self.short
    }
    fn limiting_state(&self) -> Option<usize> {
        if !self.modal() {
            return self.rk.limiting_state();
        }
        // `tmp` holds the scaled errors of the last trial step
        largest_error(&self.tmp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::ModelSpec;
    use crate::system::System;

    fn oscillator() -> System {
        let v = serde_json::json!({"components": [
            {"type": "speed_source", "name": "drive", "speed": {"kind": "constant", "rpm": 600.0}},
            {"type": "inertia", "name": "b", "inertia": 0.005},
            {"type": "coupling", "name": "shaft", "between": ["drive", "b"], "stiffness": 1e4, "damping": 0.5}]});
        System::build(&ModelSpec::from_json(&v.to_string()).unwrap()).unwrap()
    }

    fn stepper(n: usize) -> Expo {
        Expo::new(n, 1e-5, 1e-2, 1e-4, 1e-6, vec![1e-5; n], vec![0.0; n], false)
    }

    #[test]
    fn a_repeated_combination_reuses_its_basis() {
        let sys = oscillator();
        let mut dy = Dynamics::new(&sys);
        let y = vec![0.0; sys.n_states];
        let mut e = stepper(y.len());
        for _ in 0..10 {
            e.reset(&mut dy, 0.0, &y);
        }
        assert_eq!(e.decompositions, 1);
        assert!(e.modal());
    }

    #[test]
    fn combinations_that_never_repeat_hand_the_run_to_dopri5_and_the_cache_stays_bounded() {
        // every reset meets a combination not seen before (the element states are made up:
        // this model's equations do not read them, so each basis is the same and valid)
        let sys = oscillator();
        let mut dy = Dynamics::new(&sys);
        let y = vec![0.0; sys.n_states];
        let mut e = stepper(y.len());
        for k in 0..(MISS_FLOOR as usize + 50) {
            dy.modes.seg = vec![(k % 60000) as u16];
            e.reset(&mut dy, 0.0, &y);
            assert!(e.cache.len() <= CACHE_MAX);
        }
        // given up after MISS_FLOOR decompositions: DOPRI5 from there on, no new basis
        assert!(e.given_up && !e.modal());
        assert_eq!(e.decompositions, MISS_FLOOR);
        // and it still steps: DOPRI5 through the same trait
        let h = e.proposed();
        assert!(h > 0.0 && e.try_step(&mut dy, 0.0, &y, h, false).is_ok());
    }

    #[test]
    fn the_cache_is_emptied_when_full() {
        let sys = oscillator();
        let mut dy = Dynamics::new(&sys);
        let y = vec![0.0; sys.n_states];
        let mut e = stepper(y.len());
        // each new combination followed by enough repeats that the run is not given up
        for k in 0..(CACHE_MAX + 10) {
            dy.modes.seg = vec![k as u16];
            for _ in 0..MISS_RATIO {
                e.reset(&mut dy, 0.0, &y);
            }
            assert!(e.cache.len() <= CACHE_MAX, "{}", e.cache.len());
        }
        assert!(!e.given_up);
        assert_eq!(e.decompositions as usize, CACHE_MAX + 10);
    }

    #[test]
    fn phi_series_and_closed_forms_agree_at_the_switch_point() {
        for lam in [C64::new(-3.0, 40.0), C64::new(-1e3, 0.0), C64::new(0.0, 2e4)] {
            let s = Slot::new(0, lam.im != 0.0, lam);
            let tau = SERIES_BELOW / s.lam_abs;
            let a = phis_series(lam, tau, SERIES_BELOW * (1.0 - 1e-12));
            let b = phis_from(s.inv, tau, (lam * tau).exp());
            for (x, y) in [(a.0, b.0), (a.1, b.1), (a.2, b.2)] {
                assert!((x - y).norm() <= 1e-13 * y.norm(), "{lam}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn real_phis_agree_with_the_complex_ones_on_both_sides_of_the_switch() {
        for lam in [-3.0, -1e3, 2.5, -4e4] {
            let s = Slot::new(0, false, C64::new(lam, 0.0));
            for zt in [1e-5, 0.005, 0.05, 0.0999, 0.1, 0.5, 3.0] {
                let tau = zt / lam.abs();
                let c = if zt < SERIES_BELOW {
                    phis_series(s.lam, tau, zt)
                } else {
                    phis_from(s.inv, tau, (s.lam * tau).exp())
                };
                let r = phis(&s, tau);
                for (x, y) in [(r.0, c.0), (r.1, c.1), (r.2, c.2)] {
                    assert!(
                        x.im == 0.0 && (x.re - y.re).abs() <= 4.0 * f64::EPSILON * y.re.abs(),
                        "{lam} {zt}: {x} vs {y}"
                    );
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_fused_output_kernel_matches_the_advance_and_the_dot_products() {
        if simd::Fma::detect().is_none() {
            return;
        }
        let np = padded(21);
        let val = |i: usize, s: f64| ((i * 7919 + 13) % 1009) as f64 / 1009.0 * s - 0.5 * s;
        // every lane a pair, then 12 pairs and 9 real modes (their imaginary parts zero)
        for pair_lanes in [np / 4, 3] {
            let real = |i: usize| i >= 4 * pair_lanes;
            let mut k: Vec<Vec<f64>> =
                (0..6).map(|j| (0..np).map(|i| val(i + 31 * j, if j < 2 { 1.0 } else { 1e-3 })).collect()).collect();
            let mut rows: Vec<Vec<f64>> =
                (0..4).map(|r| (0..2 * np).map(|i| val(i + 101 * r, 2.0)).collect()).collect();
            let mut dz0: Vec<f64> = (0..2 * np).map(|i| val(i + 7, 1e-2)).collect();
            for i in (0..np).filter(|&i| real(i)) {
                (k[1][i], k[3][i], k[5][i], dz0[np + i]) = (0.0, 0.0, 0.0, 0.0);
                rows.iter_mut().for_each(|r| r[np + i] = 0.0);
            }
            let sp = 3.7e-4;
            let (mut a, mut b) = (dz0.clone(), dz0.clone());
            let kr = [&k[0][..], &k[1][..], &k[2][..], &k[3][..], &k[4][..], &k[5][..]];
            // SAFETY: the CPU has AVX2 and FMA (checked above)
            let v = unsafe {
                advance_dot_avx2(&mut a, kr, sp, [&rows[0][..], &rows[1][..], &rows[2][..], &rows[3][..]], pair_lanes)
            };
            advance_kernel(&mut b, &k[0], &k[1], &k[2], &k[3], &k[4], &k[5], sp);
            for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                assert!((x - y).abs() <= 4.0 * f64::EPSILON * y.abs().max(1e-2), "{pair_lanes} {i}: {x} vs {y}");
            }
            for r in 0..4 {
                let want: f64 = rows[r].iter().zip(&b).map(|(p, q)| p * q).sum();
                let scale: f64 = rows[r].iter().zip(&b).map(|(p, q)| (p * q).abs()).sum();
                assert!((v[r] - want).abs() <= 1e-14 * scale, "row {r}: {} vs {want}", v[r]);
            }
        }
    }
}
