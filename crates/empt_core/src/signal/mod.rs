//! Resonance-residual fault detection (Fig 5.13, 5.18) and the signal tools it is built from.
//!
//! - [`park`]: abc <-> dq (amplitude-invariant, q leading d, phase order of (5.11));
//! - [`order`]: computed order tracking (time -> uniform shaft-angle grid), tachometer and
//!   encoder angle reconstruction;
//! - [`spectrum`]: planned real FFT with a 0-peak amplitude convention;
//! - [`residual`]: the pipeline object [`ResonanceResidual`], planned once and run many times;
//! - [`matched`]: the model-based matched filter (a simulated fault signature as template);
//! - [`stats`]: incomplete beta and F-distribution tail for the fault-order comb test;
//! - [`measure`]: realism helpers (noise at an SNR, ADC and encoder quantisation, PMSM harmonics).
//!
//! Conventions used throughout: angles in rad, frequencies in Hz, shaft orders in cycles per
//! mechanical revolution, amplitudes 0-peak.

pub mod matched;
pub mod measure;
pub mod order;
pub mod park;
pub mod residual;
pub mod spectrum;
mod split_fft;
pub mod stats;

pub use matched::{MatchedFilter, MatchedResult};
pub use order::{angle_from_encoder_counts, angle_from_tacho, synchronous_average, OrderGrid, OrderResampler};
pub use park::{abc_to_dq, abc_to_dq_sample, dq_to_abc, dq_to_abc_sample};
pub use residual::{
    Band, Component, Current, Line, Prepared, ResidualConfig, ResidualParams, ResidualResult, ResonanceResidual,
};
pub use spectrum::AmplitudeSpectrum;

use crate::error::SignalError;

pub(crate) fn invalid(field: &str, value: f64, allowed: impl Into<String>) -> SignalError {
    SignalError::InvalidParameter { field: field.to_string(), value, allowed: allowed.into() }
}

/// Every value finite, else `NonFinite` with the first bad index.
pub(crate) fn check_finite(field: &str, x: &[f64]) -> Result<(), SignalError> {
    // a branch-free test per block (vectorised), the index searched only in a failing block
    const BLOCK: usize = 512;
    let bad = |b: &[f64]| !b.iter().fold(true, |ok, v| ok & v.is_finite());
    // a long record on every core (the first failing block still decides the index)
    let bad_block = if x.len() >= 1 << 16 {
        use rayon::prelude::*;
        x.par_chunks(BLOCK).position_first(|b| bad(b))
    } else {
        x.chunks(BLOCK).position(bad)
    };
    match bad_block.and_then(|k| x[k * BLOCK..].iter().position(|v| !v.is_finite()).map(|i| k * BLOCK + i)) {
        Some(index) => Err(SignalError::NonFinite { field: field.to_string(), index }),
        None => Ok(()),
    }
}

/// A row-major `(n, cols)` array: `n` rows (`WrongLength` counts rows, field `field`) of finite
/// values (`NonFinite` names the column, `field[:, j]`, and the row).
pub(crate) fn check_rows(field: &str, x: &[f64], cols: usize, n: usize) -> Result<(), SignalError> {
    if x.len() != cols * n {
        return Err(SignalError::WrongLength { field: field.to_string(), expected: n, found: x.len() / cols });
    }
    check_finite(field, x).map_err(|e| match e {
        SignalError::NonFinite { index, .. } => {
            SignalError::NonFinite { field: format!("{field}[:, {}]", index % cols), index: index / cols }
        }
        other => other,
    })
}

pub(crate) fn check_len(field: &str, x: &[f64], expected: usize) -> Result<(), SignalError> {
    if x.len() == expected {
        Ok(())
    } else {
        Err(SignalError::WrongLength { field: field.to_string(), expected, found: x.len() })
    }
}

pub(crate) fn check_positive(field: &str, v: f64) -> Result<f64, SignalError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(field, v, "finite and > 0"))
    }
}
