//! Seeding and parameter distributions.
//!
//! Run `i` of a sweep with master seed `s` draws everything random (its parameter samples and
//! its measurement noise) from `run_seed(s, i)` alone, so a run's result does not depend on the
//! number of workers, the order runs are executed in, or the machine (local threads or Dask).

use super::SweepError;
use rand::Rng;
use rand_distr::{Distribution, LogNormal, Normal};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// SplitMix64 (Steele, Lea & Flood 2014): one step of the generator from state `z`.
#[must_use]
pub fn splitmix64(z: u64) -> u64 {
    let mut z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of run `index`: `splitmix64(splitmix64(master) + index)`; a function of both alone.
#[must_use]
pub fn run_seed(master: u64, index: u64) -> u64 {
    splitmix64(splitmix64(master).wrapping_add(index))
}

/// Increment of the parameter-sampling stream (distinct from the noise streams of
/// [`crate::signal::measure::add_white_noise_inplace`]).
const SAMPLING_STREAM: u128 = 0x5851_f42d_4c95_7f2d_1405_7b7e_f767_814f;

/// The `Pcg64` that samples run parameters, seeded from a run seed.
#[must_use]
pub fn sampling_rng(seed: u64) -> Pcg64 {
    let state = (u128::from(seed) << 64) | u128::from(splitmix64(seed));
    Pcg64::new(state, SAMPLING_STREAM)
}

/// A parameter's distribution.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Dist {
    /// Always `value` (any JSON value).
    Fixed { value: Value },
    /// The values of a full-factorial design: the grid parameters together form the product
    /// of their value lists (the last grid parameter varying fastest); run `i` takes point
    /// `i mod G`.
    Grid { values: Vec<Value> },
    /// Uniform on `[low, high)`.
    Uniform { low: f64, high: f64 },
    /// Gaussian.
    Normal { mean: f64, std: f64 },
    /// `exp(N(mu, sigma))`; `exp(mu)` is the median.
    LogNormal { mu: f64, sigma: f64 },
    /// One of `values` (any JSON values), equally likely or with `weights`.
    Choice {
        values: Vec<Value>,
        #[serde(default)]
        weights: Option<Vec<f64>>,
    },
}

impl Dist {
    /// Check the distribution's numbers.
    ///
    /// # Errors
    /// [`SweepError::Distribution`] naming the parameter and what is wrong.
    pub fn validate(&self, parameter: &str) -> Result<(), SweepError> {
        let bad = |message: String| Err(SweepError::Distribution { parameter: parameter.to_string(), message });
        let finite = |name: &str, v: f64| -> Result<(), SweepError> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(SweepError::Distribution {
                    parameter: parameter.to_string(),
                    message: format!("`{name}` = {v} is not finite"),
                })
            }
        };
        match self {
            Dist::Fixed { .. } => Ok(()),
            Dist::Grid { values } if values.is_empty() => bad("grid needs at least one value".into()),
            Dist::Grid { .. } => Ok(()),
            Dist::Uniform { low, high } => {
                finite("low", *low)?;
                finite("high", *high)?;
                if high < low {
                    return bad(format!("uniform needs low <= high, got low = {low}, high = {high}"));
                }
                Ok(())
            }
            Dist::Normal { mean, std } => {
                finite("mean", *mean)?;
                finite("std", *std)?;
                if *std < 0.0 {
                    return bad(format!("normal needs std >= 0, got {std}"));
                }
                Ok(())
            }
            Dist::LogNormal { mu, sigma } => {
                finite("mu", *mu)?;
                finite("sigma", *sigma)?;
                if *sigma < 0.0 {
                    return bad(format!("log_normal needs sigma >= 0, got {sigma}"));
                }
                Ok(())
            }
            Dist::Choice { values, weights } => {
                if values.is_empty() {
                    return bad("choice needs at least one value".into());
                }
                if let Some(w) = weights {
                    if w.len() != values.len() {
                        return bad(format!("choice has {} values but {} weights", values.len(), w.len()));
                    }
                    if w.iter().any(|x| !(x.is_finite() && *x >= 0.0)) || w.iter().sum::<f64>() <= 0.0 {
                        return bad("choice weights must be finite, >= 0 and not all 0".into());
                    }
                }
                Ok(())
            }
        }
    }

    /// Values that the distribution can give, used to check a path once before the sweep:
    /// every listed value of a grid or choice, the centre of a continuous distribution.
    #[must_use]
    pub fn representatives(&self) -> Vec<Value> {
        let num = |v: f64| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number);
        match self {
            Dist::Fixed { value } => vec![value.clone()],
            Dist::Grid { values } | Dist::Choice { values, .. } => representative_values(values),
            Dist::Uniform { low, high } => vec![num(0.5 * (low + high))],
            Dist::Normal { mean, .. } => vec![num(*mean)],
            Dist::LogNormal { mu, .. } => vec![num(mu.exp())],
        }
    }

    /// Number of grid values (1 for the others).
    #[must_use]
    pub fn grid_len(&self) -> usize {
        match self {
            Dist::Grid { values } => values.len(),
            _ => 1,
        }
    }

    /// Draw one value. `grid_index` is this parameter's coordinate of the run's grid point.
    /// Returns the value and, for a grid or choice, the index of the value taken.
    pub fn sample(&self, rng: &mut Pcg64, grid_index: usize) -> (Value, Option<usize>) {
        let num = |v: f64| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number);
        match self {
            Dist::Fixed { value } => (value.clone(), None),
            Dist::Grid { values } => (values[grid_index % values.len()].clone(), Some(grid_index % values.len())),
            Dist::Uniform { low, high } => {
                let u: f64 = rng.random();
                (num(low + (high - low) * u), None)
            }
            Dist::Normal { mean, std } => {
                let v = Normal::new(*mean, *std).map_or(*mean, |d| d.sample(rng));
                (num(v), None)
            }
            Dist::LogNormal { mu, sigma } => {
                let v = LogNormal::new(*mu, *sigma).map_or(mu.exp(), |d| d.sample(rng));
                (num(v), None)
            }
            Dist::Choice { values, weights } => {
                let i = match weights {
                    None => rng.random_range(0..values.len()),
                    Some(w) => {
                        // inverse CDF on one uniform draw
                        let total: f64 = w.iter().sum();
                        let mut u: f64 = rng.random::<f64>() * total;
                        let mut k = values.len() - 1;
                        for (j, x) in w.iter().enumerate() {
                            if u < *x {
                                k = j;
                                break;
                            }
                            u -= x;
                        }
                        k
                    }
                };
                (values[i].clone(), Some(i))
            }
        }
    }
}

/// The values of a grid or choice that a path check must see: every distinct value that is not
/// a number (a condition name, a table), and of the numbers the smallest, the largest and the
/// first of each JSON kind (unsigned, signed, float). A path takes one number of a kind as it
/// takes another, so a grid of 172,116 numbers is checked with at most five parses.
fn representative_values(values: &[Value]) -> Vec<Value> {
    let mut out: Vec<Value> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let (mut lo, mut hi): (Option<&Value>, Option<&Value>) = (None, None);
    let mut kinds = [false; 3];
    for v in values {
        if let Some(x) = v.as_f64() {
            if lo.and_then(Value::as_f64).is_none_or(|l| x < l) {
                lo = Some(v);
            }
            if hi.and_then(Value::as_f64).is_none_or(|h| x > h) {
                hi = Some(v);
            }
            let k = if v.is_u64() {
                0
            } else if v.is_i64() {
                1
            } else {
                2
            };
            if !kinds[k] {
                kinds[k] = true;
                out.push(v.clone());
            }
        } else if seen.insert(v.to_string()) {
            out.push(v.clone());
        }
    }
    for v in [lo, hi].into_iter().flatten() {
        if !out.contains(v) {
            out.push(v.clone());
        }
    }
    out
}
