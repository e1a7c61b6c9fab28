//! Planned real FFT with the 0-peak amplitude convention.
//!
//! For a record of `n` samples and its DFT `X_k = sum_j x_j e^{-2 pi i jk/n}`:
//! `A_0 = |X_0|/n` (the mean), `A_k = 2|X_k|/n` for `0 < k < n/2`, and `A_{n/2} = |X_{n/2}|/n`
//! for even `n`. A tone `a cos(2 pi k0 j/n + phi)` on bin `k0` therefore reads `A_k0 = a`.

use crate::error::SignalError;
use crate::signal::{check_finite, check_len, invalid};
use realfft::num_complex::Complex64;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::Arc;

/// 0-peak amplitudes of the bins `bins` of a half spectrum `spec` of a real record of length
/// `n`, into the same bins of `out` (the others are left as they are).
pub fn amplitudes_into(spec: &[Complex64], n: usize, out: &mut [f64], bins: std::ops::RangeInclusive<usize>) {
    let scale = 2.0 / n as f64;
    let (lo, hi) = (*bins.start(), *bins.end());
    // sqrt(re^2 + im^2), not `norm` (hypot, 6% of the whole pipeline): a spectrum of finite
    // samples of magnitude below 1e150 cannot overflow the squares. No `mul_add`: without FMA
    // in the target it is a libm call per bin.
    for (o, x) in out[lo..=hi].iter_mut().zip(&spec[lo..=hi]) {
        *o = (x.re * x.re + x.im * x.im).sqrt() * scale;
    }
    if lo == 0 {
        out[0] *= 0.5;
    }
    if n % 2 == 0 && spec.len() == n / 2 + 1 && hi == spec.len() - 1 {
        out[hi] *= 0.5;
    }
}

/// A planned forward real FFT of one length, with its scratch: plan once, run many.
pub struct AmplitudeSpectrum {
    n: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    input: Vec<f64>,
    spectrum: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl AmplitudeSpectrum {
    /// Plan an FFT of length `n`.
    ///
    /// # Errors
    /// `InvalidParameter` for `n < 2`.
    pub fn new(n: usize) -> Result<Self, SignalError> {
        if n < 2 {
            return Err(invalid("n", n as f64, ">= 2 samples"));
        }
        crate::resources::check_memory(
            &format!("a spectrum of {n} samples"),
            4.0 * crate::resources::f64_bytes(n as f64),
            "analyse a shorter record",
        )
        .map_err(SignalError::TooLarge)?;
        let r2c = RealFftPlanner::<f64>::new().plan_fft_forward(n);
        let spectrum = r2c.make_output_vec();
        let scratch = r2c.make_scratch_vec();
        Ok(Self { n, r2c, input: vec![0.0; n], spectrum, scratch })
    }

    /// Record length.
    #[must_use]
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false (a plan has at least two samples).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of bins of the half spectrum, `n/2 + 1`.
    #[must_use]
    pub fn n_bins(&self) -> usize {
        self.n / 2 + 1
    }

    /// Complex half spectrum of `x` (unnormalised DFT), held in the planner.
    ///
    /// # Errors
    /// `WrongLength`, `NonFinite`.
    pub fn complex(&mut self, x: &[f64]) -> Result<&[Complex64], SignalError> {
        check_len("x", x, self.n)?;
        check_finite("x", x)?;
        self.input.copy_from_slice(x);
        self.r2c
            .process_with_scratch(&mut self.input, &mut self.spectrum, &mut self.scratch)
            .map_err(|e| invalid("fft", self.n as f64, format!("realfft: {e}")))?;
        Ok(&self.spectrum)
    }

    /// 0-peak amplitudes of `x` into `out` (length `n/2 + 1`), allocation-free.
    ///
    /// # Errors
    /// `WrongLength`, `NonFinite`.
    pub fn amplitude_inplace(&mut self, x: &[f64], out: &mut [f64]) -> Result<(), SignalError> {
        let nb = self.n_bins();
        if out.len() != nb {
            return Err(SignalError::WrongLength { field: "out".into(), expected: nb, found: out.len() });
        }
        let n = self.n;
        self.complex(x)?;
        amplitudes_into(&self.spectrum, n, out, 0..=self.spectrum.len() - 1);
        Ok(())
    }

    /// `(frequency, amplitude)` of `x` sampled at `fs` (any unit: Hz, or samples per revolution
    /// for an order spectrum).
    ///
    /// ```
    /// use empt_core::signal::AmplitudeSpectrum;
    /// let n = 64;
    /// let x: Vec<f64> = (0..n).map(|j| 1.5 * (2.0 * std::f64::consts::PI * 5.0 * j as f64 / n as f64).cos()).collect();
    /// let (f, a) = AmplitudeSpectrum::new(n).unwrap().amplitude(&x, n as f64).unwrap();
    /// assert_eq!(f[5], 5.0);
    /// assert!((a[5] - 1.5).abs() < 1e-12);
    /// ```
    ///
    /// # Errors
    /// `WrongLength`, `NonFinite`, `InvalidParameter` for a bad `fs`.
    pub fn amplitude(&mut self, x: &[f64], fs: f64) -> Result<(Vec<f64>, Vec<f64>), SignalError> {
        crate::signal::check_positive("fs", fs)?;
        let mut a = vec![0.0; self.n_bins()];
        self.amplitude_inplace(x, &mut a)?;
        let df = fs / self.n as f64;
        let f = (0..a.len()).map(|k| k as f64 * df).collect();
        Ok((f, a))
    }
}
