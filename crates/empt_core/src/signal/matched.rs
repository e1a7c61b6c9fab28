//! A model-based matched filter: the simulated signature of a fault as the template.
//!
//! With `h` the healthy model's analysed signal and `c` the faulty model's, both on the same
//! angle grid, the template is the signature `s = c - h`. For a record `y` on that grid the
//! least-squares fault fraction, noise and statistic are
//!
//! ```text
//! a = <y - h, s> / <s, s>      e = y - h - a s      sigma^2 = <e, e> / (N - 1)
//! z = a ||s|| / sigma
//! ```
//!
//! Under white Gaussian noise of standard deviation `sigma` per sample, `z ~ N(0, 1)` for a
//! healthy record and `z ~ N(d', 1)` for the faulty one, with `d' = ||s|| / sigma`: the
//! separation of the ideal detector for that signature (Neyman-Pearson for a known signal in
//! white noise), `AUC = Phi(d' / sqrt 2)`. `d'` grows as the square root of the record length,
//! since `||s||^2` adds up over the record.

use crate::error::SignalError;
use crate::signal::{check_finite, check_len, invalid};

/// The template, planned once and applied to many records.
#[derive(Debug, Clone)]
pub struct MatchedFilter {
    reference: Vec<f64>,
    template: Vec<f64>,
    energy: f64,
}

/// The matched filter's answer for one record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchedResult {
    /// least-squares fraction of the template in the record (1 = the modelled fault)
    pub fraction: f64,
    /// `a ||s|| / sigma`: N(0, 1) for a healthy record in white noise
    pub statistic: f64,
    /// noise standard deviation per sample left after removing `h + a s`
    pub sigma: f64,
    /// `||s|| / sigma`: the separation this record's noise leaves the ideal detector
    pub d_prime: f64,
}

impl MatchedFilter {
    /// Template from the healthy and faulty model signals on one grid.
    ///
    /// # Errors
    /// `WrongLength` for different lengths or fewer than 2 samples, `NonFinite`,
    /// `InvalidParameter` when the two signals are identical (no signature).
    pub fn new(healthy: &[f64], faulty: &[f64]) -> Result<Self, SignalError> {
        if healthy.len() < 2 {
            return Err(SignalError::WrongLength { field: "healthy".into(), expected: 2, found: healthy.len() });
        }
        check_len("faulty", faulty, healthy.len())?;
        check_finite("healthy", healthy)?;
        check_finite("faulty", faulty)?;
        let template: Vec<f64> = faulty.iter().zip(healthy).map(|(c, h)| c - h).collect();
        let energy: f64 = template.iter().map(|s| s * s).sum();
        if !(energy > 0.0) {
            return Err(invalid("faulty", 0.0, "a signal that differs from `healthy` (the signature is zero)"));
        }
        Ok(Self { reference: healthy.to_vec(), template, energy })
    }

    /// Samples in the template.
    #[must_use]
    pub fn len(&self) -> usize {
        self.template.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.template.is_empty()
    }

    /// `||s||`, the signature's norm.
    #[must_use]
    pub fn signature_norm(&self) -> f64 {
        self.energy.sqrt()
    }

    /// Apply to a record on the template's grid.
    ///
    /// # Errors
    /// `WrongLength`, `NonFinite`.
    pub fn apply(&self, record: &[f64]) -> Result<MatchedResult, SignalError> {
        check_len("record", record, self.template.len())?;
        check_finite("record", record)?;
        let mut dot = 0.0;
        for ((y, h), s) in record.iter().zip(&self.reference).zip(&self.template) {
            dot += (y - h) * s;
        }
        let a = dot / self.energy;
        let mut ee = 0.0;
        for ((y, h), s) in record.iter().zip(&self.reference).zip(&self.template) {
            let e = y - h - a * s;
            ee += e * e;
        }
        let sigma = (ee / (record.len() - 1) as f64).sqrt();
        let norm = self.energy.sqrt();
        let (statistic, d_prime) = if sigma > 0.0 { (a * norm / sigma, norm / sigma) } else { (f64::INFINITY * a.signum(), f64::INFINITY) };
        Ok(MatchedResult { fraction: a, statistic, sigma, d_prime })
    }

    /// `d' = ||s|| / sigma` for a known noise standard deviation per sample.
    ///
    /// # Errors
    /// `InvalidParameter` for a non-positive `sigma`.
    pub fn d_prime(&self, sigma: f64) -> Result<f64, SignalError> {
        crate::signal::check_positive("sigma", sigma)?;
        Ok(self.energy.sqrt() / sigma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_the_fraction_of_a_noiseless_template() {
        let h: Vec<f64> = (0..100).map(|k| (k as f64 * 0.1).sin()).collect();
        let c: Vec<f64> = h.iter().enumerate().map(|(k, v)| v + 0.01 * (k as f64 * 0.37).cos()).collect();
        let mf = MatchedFilter::new(&h, &c).unwrap();
        let y: Vec<f64> = h.iter().zip(&c).map(|(h, c)| h + 0.5 * (c - h)).collect();
        let r = mf.apply(&y).unwrap();
        assert!((r.fraction - 0.5).abs() < 1e-12);
        assert!(r.sigma < 1e-12);
    }
}
