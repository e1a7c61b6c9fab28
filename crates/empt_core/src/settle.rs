//! How long a run must pre-roll before its samples are on the settled (periodic) response.
//!
//! A run starts from the operating point at mean mesh stiffness (docs/model.md, operating
//! point). That state differs from the periodic steady state by the forced response to the
//! mesh-stiffness variation (of the order of 1e-5 A in the testbed's generator `i_q`), and the
//! difference decays with the slowest mode of the linearised drive (the speed and current loops
//! with the shafts): over about a second on the testbed. [`settle_time`] is the time for that
//! slowest decaying mode to fall by [`SETTLE_DECAY`], read off the eigenvalues of the
//! linearised system at the operating point ([`crate::modal::linearize`]).

use crate::error::{EmptError, ModelError};
use crate::model::System;

/// Factor by which the slowest mode must decay during the pre-roll (e^-9.2 = 1e-4).
pub const SETTLE_DECAY: f64 = 1e-4;

/// Longest pre-roll [`settle_time`] proposes (s): a lightly damped model is capped here, and the
/// result says so through [`Settle::capped`].
pub const MAX_SETTLE: f64 = 10.0;

/// The proposed pre-roll and the decay rate it comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settle {
    /// pre-roll (s)
    pub time: f64,
    /// slowest decay rate `-Re(lambda)` among the non-rigid modes (1/s)
    pub slowest_decay_rate: f64,
    /// true when the proposed time exceeded [`MAX_SETTLE`] and was capped
    pub capped: bool,
}

/// Pre-roll for `sys`: `ln(1/SETTLE_DECAY) / sigma_min`, with `sigma_min` the slowest decay rate
/// of the linearised system at its operating point (eigenvalues with `|lambda| < 1e-6 |lambda|_max`
/// are the free rigid-body angle and carry no transient).
///
/// # Errors
/// The operating-point errors of [`crate::modal::linearize`].
pub fn settle_time(sys: &System) -> Result<Settle, EmptError> {
    let jac = crate::modal::linearize(sys)?;
    if jac.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::SteadyState { message: "non-finite Jacobian at the operating point".into() }.into());
    }
    let eig = jac.complex_eigenvalues();
    let lmax = eig.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let sigma = eig.iter().filter(|l| l.norm() > 1e-6 * lmax).map(|l| -l.re).fold(f64::INFINITY, f64::min);
    let ideal = if sigma > 0.0 && sigma.is_finite() { (1.0 / SETTLE_DECAY).ln() / sigma } else { f64::INFINITY };
    let capped = !(ideal <= MAX_SETTLE);
    Ok(Settle { time: if capped { MAX_SETTLE } else { ideal }, slowest_decay_rate: sigma, capped })
}
