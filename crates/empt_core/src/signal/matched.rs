//! A model-based matched filter: the simulated signature of a fault as the template.
//!
//! With `h` the healthy model's analysed signal and `c` the faulty model's, both on the same
//! angle grid, the template is the signature `s = c - h`. A record `y` on that grid leaves the
//! difference `e = y - h`; in the frequency domain (real FFT of length `m`, bins `k`) the
//! whitened matched filter is
//!
//! ```text
//! z = sum_k c_k Re(E_k conj(S_k)) / P_k / d'      d'^2 = sum_k c_k |S_k|^2 / P_k
//! ```
//!
//! with `c_k = 2` for the bins between DC and Nyquist (1 at DC and Nyquist) and `P_k = E|N_k|^2`
//! the noise power of bin `k`, estimated from the record itself as the median of `|E_j|^2` over
//! `k +- PSD_HALF_WIDTH` bins divided by `ln 2` (the median of an exponential variable). Bins
//! where the template has a line (`|S_j|^2` above `1e-6` of its peak) are left out of the
//! estimate, so a faulty record's own signature does not inflate its noise. The per-bin noise
//! makes the statistic right for coloured noise too: a resampled record's noise is not white
//! (the interpolation filters it).
//!
//! For Gaussian noise `z ~ N(0, 1)` on a healthy record and `z ~ N(d', 1)` on the faulty one:
//! `d'` is the separation of the ideal detector for that signature (Neyman-Pearson for a known
//! signal), `AUC = Phi(d' / sqrt 2)`; for white noise of variance `sigma^2` per sample
//! `d' = ||s|| / sigma`. `d'` grows as the square root of the record length, since `||s||^2`
//! adds up over the record. A record may hold several components (e.g. `i_d` then `i_q`) as
//! equal-length segments, each with its own spectrum and noise.

use crate::error::SignalError;
use crate::signal::{check_finite, check_len, invalid};
use realfft::num_complex::Complex64;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::Arc;

/// Bins each side of a bin over which its noise power is estimated (median): the median of
/// `2 x 64 + 1` exponential variables scatters by 12 %, which widens `z` by about 1.5 %.
pub const PSD_HALF_WIDTH: usize = 64;

/// The template, planned once and applied to many records.
#[derive(Clone)]
pub struct MatchedFilter {
    reference: Vec<f64>,
    /// template spectrum per segment
    spectra: Vec<Vec<Complex64>>,
    /// per segment: bins free of template lines, usable for the noise estimate
    quiet: Vec<Vec<bool>>,
    segment: usize,
    fft: Arc<dyn RealToComplex<f64>>,
}

impl std::fmt::Debug for MatchedFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MatchedFilter").field("len", &self.reference.len()).field("segment", &self.segment).finish()
    }
}

/// The matched filter's answer for one record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchedResult {
    /// fraction of the template in the record, `z / d'` (1 = the modelled fault)
    pub fraction: f64,
    /// `N(0, 1)` for a healthy record in Gaussian noise
    pub statistic: f64,
    /// noise standard deviation per sample (from the median noise power)
    pub sigma: f64,
    /// the separation this record's noise leaves the ideal detector
    pub d_prime: f64,
}

fn bin_weight(k: usize, m: usize) -> f64 {
    if k == 0 || (m % 2 == 0 && k == m / 2) {
        1.0
    } else {
        2.0
    }
}

impl MatchedFilter {
    /// Template from the healthy and faulty model signals on one grid, one segment.
    ///
    /// # Errors
    /// As [`MatchedFilter::with_segments`].
    pub fn new(healthy: &[f64], faulty: &[f64]) -> Result<Self, SignalError> {
        Self::with_segments(healthy, faulty, 1)
    }

    /// Template whose records hold `segments` equal-length components one after the other.
    ///
    /// # Errors
    /// `WrongLength` for different lengths, a length not a multiple of `segments` or segments
    /// shorter than `4 PSD_HALF_WIDTH` samples; `NonFinite`; `InvalidParameter` when the two
    /// signals are identical (no signature) or `segments` is 0.
    pub fn with_segments(healthy: &[f64], faulty: &[f64], segments: usize) -> Result<Self, SignalError> {
        if segments == 0 || segments > 64 {
            return Err(invalid("segments", segments as f64, "integer in [1, 64]"));
        }
        check_len("faulty", faulty, healthy.len())?;
        check_finite("healthy", healthy)?;
        check_finite("faulty", faulty)?;
        let seg = healthy.len() / segments;
        if seg * segments != healthy.len() || seg < 4 * PSD_HALF_WIDTH {
            return Err(SignalError::WrongLength {
                field: "healthy".into(),
                expected: segments * seg.max(4 * PSD_HALF_WIDTH),
                found: healthy.len(),
            });
        }
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(seg);
        let mut spectra = Vec::with_capacity(segments);
        let mut energy = 0.0;
        for j in 0..segments {
            let mut s: Vec<f64> = (j * seg..(j + 1) * seg).map(|i| faulty[i] - healthy[i]).collect();
            energy += s.iter().map(|v| v * v).sum::<f64>();
            let mut out = fft.make_output_vec();
            fft.process(&mut s, &mut out).map_err(|e| invalid("fft", seg as f64, e.to_string()))?;
            spectra.push(out);
        }
        if !(energy > 0.0) {
            return Err(invalid("faulty", 0.0, "a signal that differs from `healthy` (the signature is zero)"));
        }
        let peak = spectra.iter().flatten().map(|z| z.norm_sqr()).fold(0.0, f64::max);
        let quiet = spectra.iter().map(|sp| sp.iter().map(|z| z.norm_sqr() <= 1e-6 * peak).collect()).collect();
        Ok(Self { reference: healthy.to_vec(), spectra, quiet, segment: seg, fft })
    }

    /// Samples in a record.
    #[must_use]
    pub fn len(&self) -> usize {
        self.reference.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.reference.is_empty()
    }

    /// Apply to a record on the template's grid.
    ///
    /// # Errors
    /// `WrongLength`, `NonFinite`; `InvalidParameter` for a record equal to the reference (no
    /// noise to normalise by).
    pub fn apply(&self, record: &[f64]) -> Result<MatchedResult, SignalError> {
        check_len("record", record, self.reference.len())?;
        check_finite("record", record)?;
        let m = self.segment;
        let (mut num, mut den, mut p_sum, mut p_n) = (0.0, 0.0, 0.0, 0usize);
        let mut power = vec![0.0; m / 2 + 1];
        let mut window = Vec::with_capacity(2 * PSD_HALF_WIDTH + 1);
        for (j, spec) in self.spectra.iter().enumerate() {
            let mut e: Vec<f64> = (j * m..(j + 1) * m).map(|i| record[i] - self.reference[i]).collect();
            let mut ek = self.fft.make_output_vec();
            self.fft.process(&mut e, &mut ek).map_err(|err| invalid("fft", m as f64, err.to_string()))?;
            for (p, z) in power.iter_mut().zip(&ek) {
                *p = z.norm_sqr();
            }
            let nb = power.len();
            for k in 0..nb {
                let lo = k.saturating_sub(PSD_HALF_WIDTH);
                let hi = (k + PSD_HALF_WIDTH).min(nb - 1);
                window.clear();
                window.extend((lo..=hi).filter(|&i| self.quiet[j][i]).map(|i| power[i]));
                if window.len() < PSD_HALF_WIDTH / 2 {
                    // a stretch dense with lines: fall back to every bin
                    window.clear();
                    window.extend_from_slice(&power[lo..=hi]);
                }
                let mid = window.len() / 2;
                let (_, med, _) = window.select_nth_unstable_by(mid, f64::total_cmp);
                let p = *med / std::f64::consts::LN_2;
                if !(p > 0.0) {
                    continue;
                }
                let w = bin_weight(k, m);
                num += w * (ek[k] * spec[k].conj()).re / p;
                den += w * spec[k].norm_sqr() / p;
                p_sum += p;
                p_n += 1;
            }
        }
        if !(den > 0.0) {
            return Err(invalid("record", 0.0, "a record with noise (it equals the healthy reference)"));
        }
        let d_prime = den.sqrt();
        let statistic = num / d_prime;
        Ok(MatchedResult {
            fraction: statistic / d_prime,
            statistic,
            sigma: (p_sum / p_n.max(1) as f64 / m as f64).sqrt(),
            d_prime,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn white_noise_statistic_is_standard_normal_and_d_prime_is_the_norm_over_sigma() {
        let n = 4096;
        let h: Vec<f64> = (0..n).map(|k| (k as f64 * 0.1).sin()).collect();
        let c: Vec<f64> = h.iter().enumerate().map(|(k, v)| v + 0.02 * (k as f64 * 0.37).cos()).collect();
        let norm = h.iter().zip(&c).map(|(a, b)| (b - a) * (b - a)).sum::<f64>().sqrt();
        let mf = MatchedFilter::new(&h, &c).unwrap();
        let sigma = 0.5;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let (mut zs, mut ds) = (vec![], vec![]);
        for _ in 0..400 {
            let y: Vec<f64> = h
                .iter()
                .map(|v| {
                    let g: f64 = StandardNormal.sample(&mut rng);
                    v + sigma * g
                })
                .collect();
            let r = mf.apply(&y).unwrap();
            zs.push(r.statistic);
            ds.push(r.d_prime);
        }
        let mean = zs.iter().sum::<f64>() / 400.0;
        let var = zs.iter().map(|z| (z - mean) * (z - mean)).sum::<f64>() / 399.0;
        // N(0, 1): mean within 3/sqrt(400), variance within 3 sqrt(2/399)
        assert!(mean.abs() < 0.15, "mean {mean}");
        assert!((var - 1.0).abs() < 0.22, "var {var}");
        // d' = ||s|| / sigma (white noise), within the median estimate's scatter
        let d_mean = ds.iter().sum::<f64>() / 400.0;
        assert!((d_mean / (norm / sigma) - 1.0).abs() < 0.03, "{d_mean} vs {}", norm / sigma);
    }
}
