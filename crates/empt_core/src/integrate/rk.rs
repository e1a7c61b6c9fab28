//! The adaptive explicit Runge-Kutta 5(4) stepper on any [`Tableau`]: stage loops, error
//! norm, PI step control and the dense output. On CPUs with AVX2 and FMA the whole step runs
//! in a variant compiled for them (fused multiply-adds, `F = true`), detected once at run time.

use super::tableau::{dot, madd, Tableau};
use super::{lane_sum, largest_error, Projection, Stats, Stepper};
use crate::dynamics::Dynamics;
use crate::error::EmptError;

/// An adaptive explicit Runge-Kutta 5(4) stepper on tableau `T`.
pub(super) struct Rk<T: Tableau> {
    k: [Vec<f64>; 7],
    /// dense-output coefficients of the last trial step ([`Tableau::cont`]), built by
    /// `try_step` so each interpolation costs four multiply-adds per state
    cont: [Vec<f64>; 4],
    tmp: Vec<f64>,
    ynew: Vec<f64>,
    h: f64,
    hmax: f64,
    rtol: f64,
    abs: Vec<f64>,
    rel: Vec<f64>,
    rejected: u64,
    /// the CPU has AVX2 and FMA: the stage loops run in the variant compiled for them
    avx2: bool,
    /// previous accepted error (PI step control) and whether the last attempt was rejected
    err_old: f64,
    last_rejected: bool,
    tableau: std::marker::PhantomData<T>,
}

impl<T: Tableau> Rk<T> {
    pub(super) fn new(n: usize, h0: f64, hmax: f64, rtol: f64, abs: Vec<f64>, rel: Vec<f64>) -> Self {
        Rk {
            k: std::array::from_fn(|_| vec![0.0; n]),
            cont: std::array::from_fn(|_| vec![0.0; n]),
            tmp: vec![0.0; n],
            ynew: vec![0.0; n],
            h: h0,
            hmax,
            rtol,
            abs,
            rel,
            rejected: 0,
            avx2: crate::dynamics::simd::Fma::detect().is_some(),
            err_old: 1e-4,
            last_rejected: false,
            tableau: std::marker::PhantomData,
        }
    }

    /// Propose `h` for the next step (a stepper handing over to this one).
    pub(super) fn set_h(&mut self, h: f64) {
        self.h = h.min(self.hmax);
    }

    /// [`Stepper::try_step`] compiled for AVX2 and FMA (4-wide fused multiply-adds in the stage
    /// loops).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn try_step_avx2(
        &mut self,
        dy: &mut Dynamics,
        t: f64,
        y: &[f64],
        h: f64,
        limited: bool,
    ) -> Result<bool, EmptError> {
        self.step::<true>(dy, t, y, h, limited)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dense_avx2(&self, y: &[f64], th: f64, out: &mut [f64]) {
        self.dense::<true>(y, th, out)
    }

    /// One state's dense output, rounded as in the variant the CPU runs (the scalar paths:
    /// event functions, single entries).
    #[inline]
    fn eval(&self, y0: f64, c: [f64; 4], th: f64) -> f64 {
        if self.avx2 {
            T::eval::<true>(y0, c, th)
        } else {
            T::eval::<false>(y0, c, th)
        }
    }

    /// The dense output of every state, coefficients from the last step.
    #[inline(always)]
    fn dense<const F: bool>(&self, y: &[f64], th: f64, out: &mut [f64]) {
        let n = y.len();
        let [c1, c2, c3, c4] = &self.cont;
        let (c1, c2, c3, c4, out) = (&c1[..n], &c2[..n], &c3[..n], &c4[..n], &mut out[..n]);
        for i in 0..n {
            out[i] = T::eval::<F>(y[i], [c1[i], c2[i], c3[i], c4[i]], th);
        }
    }

    /// One trial step (the body of [`Stepper::try_step`], inlined into each compiled variant;
    /// `F`: fused multiply-adds).
    #[inline(always)]
    fn step<const F: bool>(
        &mut self,
        dy: &mut Dynamics,
        t: f64,
        y: &[f64],
        h: f64,
        limited: bool,
    ) -> Result<bool, EmptError> {
        let n = y.len();
        let (a, c, e) = (T::A, T::C, T::E);
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        // slices of one length, so the stage loops compile without bounds checks (and vectorise)
        let (k1, tmp, ynew) = (&mut k1[..n], &mut self.tmp[..n], &mut self.ynew[..n]);
        for i in 0..n {
            tmp[i] = madd::<F>(h, a[0][0] * k1[i], y[i]);
        }
        dy.rhs(t + c[0] * h, tmp, k2);
        let k2 = &k2[..n];
        for i in 0..n {
            tmp[i] = madd::<F>(h, dot::<F, 2>(&a[1], [k1[i], k2[i]]), y[i]);
        }
        dy.rhs(t + c[1] * h, tmp, k3);
        let k3 = &k3[..n];
        for i in 0..n {
            tmp[i] = madd::<F>(h, dot::<F, 3>(&a[2], [k1[i], k2[i], k3[i]]), y[i]);
        }
        dy.rhs(t + c[2] * h, tmp, k4);
        let k4 = &k4[..n];
        for i in 0..n {
            tmp[i] = madd::<F>(h, dot::<F, 4>(&a[3], [k1[i], k2[i], k3[i], k4[i]]), y[i]);
        }
        dy.rhs(t + c[3] * h, tmp, k5);
        let k5 = &k5[..n];
        for i in 0..n {
            tmp[i] = madd::<F>(h, dot::<F, 5>(&a[4], [k1[i], k2[i], k3[i], k4[i], k5[i]]), y[i]);
        }
        dy.rhs(t + c[4] * h, tmp, k6);
        let k6 = &k6[..n];
        // (DOPRI5's b2 = 0: adding 0 x k2 leaves every sum as it was)
        for i in 0..n {
            ynew[i] = madd::<F>(h, dot::<F, 6>(&a[5], [k1[i], k2[i], k3[i], k4[i], k5[i], k6[i]]), y[i]);
        }
        dy.rhs(t + h, ynew, k7);
        let k7 = &k7[..n];
        let (abs, rel) = (&self.abs[..n], &self.rel[..n]);
        // the scaled errors into tmp (a vector loop), then their sum of squares
        for i in 0..n {
            let err = h * dot::<F, 7>(&e, [k1[i], k2[i], k3[i], k4[i], k5[i], k6[i], k7[i]]);
            tmp[i] = err / (self.rtol * madd::<F>(rel[i], y[i].abs().max(ynew[i].abs()), abs[i]));
        }
        let err = lane_sum(tmp, |v| v * v);
        let err = (err / n as f64).sqrt();
        if !err.is_finite() {
            self.h = h * 0.2;
            self.rejected += 1;
            return Ok(false);
        }
        // PI step-size control (Hairer & Wanner's DOPRI5). Their default beta = 0.04; they note
        // that larger values (up to 0.1) stabilise the control where the step is held by
        // stability. Here it is: the 5 kHz planet modes hold the step near the stability
        // boundary, and 0.04 let it oscillate (2,925 rejections per simulated second on the
        // testbed at rtol 1e-3, against 419 with 0.08, and ~8% fewer RHS evaluations at the same
        // mesh-force error). Above ~0.11 the exponent on the current error falls below beta and
        // small errors shrink the step.
        let beta = 0.08;
        let e = err.max(1e-10);
        let fac = (0.9 * e.powf(-0.2 + 0.75 * beta) * self.err_old.powf(beta)).clamp(0.2, 5.0);
        if err <= 1.0 {
            let [c1, c2, c3, c4] = &mut self.cont;
            let (c1, c2, c3, c4) = (&mut c1[..n], &mut c2[..n], &mut c3[..n], &mut c4[..n]);
            for i in 0..n {
                let c = T::cont::<F>(h, y[i], ynew[i], [k1[i], k2[i], k3[i], k4[i], k5[i], k6[i], k7[i]]);
                c1[i] = c[0];
                c2[i] = c[1];
                c3[i] = c[2];
                c4[i] = c[3];
            }
            // an event-cut step says little about the step the error allows
            if !limited || fac < 1.0 {
                let fac = if self.last_rejected { fac.min(1.0) } else { fac };
                self.h = (h * fac).min(self.hmax);
            }
            self.err_old = e.max(1e-4);
            self.last_rejected = false;
            Ok(true)
        } else {
            self.rejected += 1;
            self.last_rejected = true;
            self.h = h * (0.9 * e.powf(-0.2)).clamp(0.2, 1.0);
            Ok(false)
        }
    }
}

impl<T: Tableau> Stepper for Rk<T> {
    fn proposed(&self) -> f64 {
        self.h.min(self.hmax)
    }
    fn try_step(&mut self, dy: &mut Dynamics, t: f64, y: &[f64], h: f64, limited: bool) -> Result<bool, EmptError> {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU has AVX2 and FMA (checked at run time in `new`)
            return unsafe { self.try_step_avx2(dy, t, y, h, limited) };
        }
        self.step::<false>(dy, t, y, h, limited)
    }
    fn y_new(&self) -> &[f64] {
        &self.ynew
    }
    fn interpolate(&self, y: &[f64], th: f64, out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `try_step`
            return unsafe { self.dense_avx2(y, th, out) };
        }
        self.dense::<false>(y, th, out)
    }
    fn interpolate_some(&self, y: &[f64], th: f64, idx: &[usize], out: &mut [f64]) {
        let [c1, c2, c3, c4] = &self.cont;
        for &i in idx {
            out[i] = self.eval(y[i], [c1[i], c2[i], c3[i], c4[i]], th);
        }
    }
    fn project(&self, y: &[f64], w: &[(usize, f64)]) -> Projection {
        let [c1, c2, c3, c4] = &self.cont;
        let mut p = [0.0; 5];
        for &(j, c) in w {
            p[0] += c * y[j];
            p[1] += c * c1[j];
            p[2] += c * c2[j];
            p[3] += c * c3[j];
            p[4] += c * c4[j];
        }
        Projection::Poly(p)
    }
    fn eval_projected(&self, p: &Projection, th: f64) -> f64 {
        let Projection::Poly(p) = p else { return f64::NAN };
        self.eval(p[0], [p[1], p[2], p[3], p[4]], th)
    }
    fn accept(&mut self) {
        self.k.swap(0, 6); // FSAL
    }
    fn reset(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]) {
        let (first, _) = self.k.split_at_mut(1);
        dy.rhs(t, y, &mut first[0]);
    }
    fn stats(&self, s: &mut Stats) {
        s.rejected = self.rejected;
    }
    fn limiting_state(&self) -> Option<usize> {
        // `tmp` holds the scaled errors of the last trial step
        largest_error(&self.tmp)
    }
}
