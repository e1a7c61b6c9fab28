//! A real FFT of even length `m` run as two real FFTs of length `m/2` on two threads.
//!
//! One radix-2 decimation-in-time step: with `E` and `O` the DFTs of the even and odd samples
//! (`M = m/2` points each) and `w^k = e^{-2 pi i k/m}`,
//! `X_k = E_k + w^k O_k` and `X_{M-k} = conj(E_k - w^k O_k)` for `k = 0..=M/2` (the second from
//! `E_{M-k} = conj(E_k)`, `w^{M-k} = -conj(w^k)`). The inverse reverses it:
//! `E_k = X_k + conj(X_{M-k})`, `O_k = (X_k - conj(X_{M-k})) conj(w^k)`, each half inverted
//! by its own real FFT. The two half transforms (`realfft`, single-threaded) run in parallel
//! (rayon), which a single transform of length `m` cannot. The result agrees with one
//! `realfft` transform of length `m` to rounding (tested below); a record of odd length is
//! transformed by `realfft` directly.

use realfft::num_complex::Complex64;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use std::sync::Arc;

const ZERO: Complex64 = Complex64 { re: 0.0, im: 0.0 };

/// Plans, twiddles and buffers of one length.
pub(crate) struct SplitRealFft {
    m: usize,
    /// half-length plans (`m` even), or full-length plans (`m` odd)
    fwd: Arc<dyn RealToComplex<f64>>,
    inv: Arc<dyn ComplexToReal<f64>>,
    /// `w^k`, `k = 0..=M/2`
    tw: Vec<Complex64>,
    even: Vec<f64>,
    odd: Vec<f64>,
    e: Vec<Complex64>,
    o: Vec<Complex64>,
    scratch_e: Vec<Complex64>,
    scratch_o: Vec<Complex64>,
}

impl SplitRealFft {
    pub(crate) fn new(planner: &mut RealFftPlanner<f64>, m: usize) -> Self {
        let split = m % 2 == 0 && m >= 4;
        let len = if split { m / 2 } else { m };
        let (fwd, inv) = (planner.plan_fft_forward(len), planner.plan_fft_inverse(len));
        let scratch_len = fwd.get_scratch_len().max(inv.get_scratch_len());
        let (half, nb) = (len, len / 2 + 1);
        let tw = if split {
            (0..nb).map(|k| Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * k as f64 / m as f64)).collect()
        } else {
            Vec::new()
        };
        SplitRealFft {
            m,
            fwd,
            inv,
            tw,
            even: vec![0.0; if split { half } else { 0 }],
            odd: vec![0.0; if split { half } else { 0 }],
            e: vec![ZERO; nb],
            o: vec![ZERO; if split { nb } else { 0 }],
            scratch_e: vec![ZERO; scratch_len],
            scratch_o: vec![ZERO; if split { scratch_len } else { 0 }],
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.m
    }

    fn split(&self) -> bool {
        !self.tw.is_empty()
    }

    /// The half spectrum (`m/2 + 1` bins) of `x` (length `m`, left unchanged) into `out`.
    pub(crate) fn forward(&mut self, x: &[f64], out: &mut [Complex64]) -> Result<(), realfft::FftError> {
        assert_eq!(x.len(), self.m);
        assert_eq!(out.len(), self.m / 2 + 1);
        if !self.split() {
            self.even.clear();
            self.even.extend_from_slice(x);
            return self.fwd.process_with_scratch(&mut self.even, out, &mut self.scratch_e);
        }
        for ((p, e), o) in x.chunks_exact(2).zip(&mut self.even).zip(&mut self.odd) {
            (*e, *o) = (p[0], p[1]);
        }
        let SplitRealFft { fwd, even, odd, e, o, scratch_e, scratch_o, tw, .. } = self;
        let (re, ro) = rayon::join(
            || fwd.process_with_scratch(even, e, scratch_e),
            || fwd.process_with_scratch(odd, o, scratch_o),
        );
        re?;
        ro?;
        let big_m = self.m / 2;
        let (lo, hi) = out.split_at_mut(big_m / 2 + 1);
        // X_k (k = 0..=M/2) into `lo`; X_{M-k} (k = 1..M/2, from the top) into `hi`
        for k in 0..=big_m / 2 {
            let t = tw[k] * o[k];
            lo[k] = e[k] + t;
            let j = big_m - k; // index of X_{M-k} in `out`
            if j > big_m / 2 {
                hi[j - (big_m / 2 + 1)] = (e[k] - t).conj();
            }
        }
        Ok(())
    }

    /// The real record (length `m`, into `out`) of the half spectrum `spec`, unnormalised as
    /// `realfft`'s inverse (`m` times the record); `spec` is used as scratch.
    pub(crate) fn inverse(&mut self, spec: &mut [Complex64], out: &mut [f64]) -> Result<(), realfft::FftError> {
        assert_eq!(out.len(), self.m);
        assert_eq!(spec.len(), self.m / 2 + 1);
        if !self.split() {
            return self.inv.process_with_scratch(spec, out, &mut self.scratch_e);
        }
        let big_m = self.m / 2;
        let nb = big_m / 2 + 1;
        for k in 0..nb {
            let (xk, xmk) = (spec[k], spec[big_m - k].conj());
            self.e[k] = xk + xmk;
            self.o[k] = (xk - xmk) * self.tw[k].conj();
        }
        // the first and (even M) last bins of a real half's spectrum are real
        self.e[0].im = 0.0;
        self.o[0].im = 0.0;
        if big_m % 2 == 0 {
            self.e[nb - 1].im = 0.0;
            self.o[nb - 1].im = 0.0;
        }
        let SplitRealFft { inv, even, odd, e, o, scratch_e, scratch_o, .. } = self;
        let (re, ro) = rayon::join(
            || inv.process_with_scratch(e, even, scratch_e),
            || inv.process_with_scratch(o, odd, scratch_o),
        );
        re?;
        ro?;
        for ((p, e), o) in out.chunks_exact_mut(2).zip(&*even).zip(&*odd) {
            (p[0], p[1]) = (*e, *o);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both directions against one `realfft` transform of the whole length, at even lengths
    /// whose halves are even and odd, and an odd length (not split).
    #[test]
    fn split_transforms_agree_with_one_real_fft() {
        let mut planner = RealFftPlanner::<f64>::new();
        for m in [4usize, 6, 10, 64, 1000, 1002, 2 * 209 * 40, 1001] {
            let x: Vec<f64> =
                (0..m).map(|i| ((i * 7919) % 1009) as f64 / 1009.0 - 0.5 + (i as f64 * 0.37).sin()).collect();
            let full = planner.plan_fft_forward(m);
            let mut xin = x.clone();
            let mut want = full.make_output_vec();
            full.process(&mut xin, &mut want).unwrap();
            let mut s = SplitRealFft::new(&mut planner, m);
            let mut got = vec![ZERO; m / 2 + 1];
            s.forward(&x, &mut got).unwrap();
            let scale = want.iter().map(|v| v.norm()).fold(0.0, f64::max);
            let err = want.iter().zip(&got).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            assert!(err <= 1e-13 * scale, "forward m = {m}: {err:e} of {scale:e}");
            let mut spec = got.clone();
            let mut back = vec![0.0; m];
            s.inverse(&mut spec, &mut back).unwrap();
            let err = x.iter().zip(&back).map(|(a, b)| (a * m as f64 - b).abs()).fold(0.0, f64::max);
            assert!(err <= 1e-12 * m as f64, "inverse m = {m}: {err:e}");
        }
    }
}
