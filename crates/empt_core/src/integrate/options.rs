//! What to run: the integration [`Method`] and the [`SimOptions`] of a run, validated once by
//! [`SimOptions::output_samples`] before anything is allocated.

use crate::error::IntegrationError;

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// implicit generalized-alpha, spectral radius at infinity `rho_inf` in [0, 1]
    GAlpha { rho_inf: f64 },
    /// explicit Dormand-Prince 5(4), adaptive
    Dopri5,
    /// explicit Tsitouras 5(4), adaptive (the same step control and events as `Dopri5`)
    Tsit5,
    /// exponential time differencing (ETD2RK) on each element-state combination's
    /// linearisation, adaptive: the linear part propagated exactly (see `integrate::expo`)
    Exponential,
}

impl Method {
    /// Parse "galpha" (rho_inf 0.9), "galpha:0.5", "midpoint" (rho_inf 1), "dopri5", "tsit5",
    /// "exponential" (or "etd2").
    pub fn parse(s: &str) -> Result<Method, IntegrationError> {
        let bad = || IntegrationError::InvalidOption {
            field: "method".into(),
            value: s.into(),
            allowed: "\"dopri5\", \"tsit5\", \"exponential\", \"galpha\", \"galpha:RHO\" (RHO in [0, 1]), \"midpoint\""
                .into(),
        };
        match s {
            "dopri5" | "rk45" | "dp5" => Ok(Method::Dopri5),
            "tsit5" => Ok(Method::Tsit5),
            "exponential" | "etd2" => Ok(Method::Exponential),
            "galpha" | "generalized-alpha" | "newmark" => Ok(Method::GAlpha { rho_inf: 0.9 }),
            "midpoint" | "trapezoidal" => Ok(Method::GAlpha { rho_inf: 1.0 }),
            _ => {
                if let Some(r) = s.strip_prefix("galpha:") {
                    let rho: f64 = r.parse().map_err(|_| bad())?;
                    if (0.0..=1.0).contains(&rho) {
                        return Ok(Method::GAlpha { rho_inf: rho });
                    }
                }
                Err(bad())
            }
        }
    }

    #[must_use]
    pub fn name(&self) -> String {
        match self {
            Method::Dopri5 => "dopri5".into(),
            Method::Tsit5 => "tsit5".into(),
            Method::Exponential => "exponential".into(),
            Method::GAlpha { rho_inf } => format!("galpha:{rho_inf}"),
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// simulated time (s)
    pub duration: f64,
    /// output sample rate (Hz)
    pub fs: f64,
    /// fixed step of a fixed-step method; cap of an adaptive one (s)
    pub dt: Option<f64>,
    pub method: Method,
    /// tolerance: error per step relative to the state scales (adaptive) and Newton tolerance
    pub rtol: f64,
    /// channel names; None = the default set
    pub channels: Option<Vec<String>>,
    /// (port, angle offset rad, speed offset rad/s) added to the steady operating point
    pub initial_deviation: Vec<(String, f64, f64)>,
    /// Pre-roll (s): the run starts at `t = -settle` from the operating point and records from
    /// `t = 0`, so the recorded samples are on the settled (periodic) response. See
    /// [`crate::settle::settle_time`] for the default the Python layer uses.
    pub settle: f64,
    /// Step budget: trial steps (accepted and rejected) before the run stops with
    /// [`IntegrationError::StepBudget`]. None: [`SimOptions::default_max_steps`].
    pub max_steps: Option<u64>,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            duration: 1.0,
            fs: 50_000.0,
            dt: None,
            method: Method::Dopri5,
            rtol: 1e-4,
            channels: None,
            initial_deviation: vec![],
            settle: 0.0,
            max_steps: None,
        }
    }
}

/// Trial steps per simulated second the default budget allows: 125x what the thesis testbed
/// needs at the default tolerance (about 40,000 a second), so that only a model whose fastest
/// element forces a far smaller step than any model of the field meets it.
pub const DEFAULT_STEPS_PER_SECOND: f64 = 5e6;

impl SimOptions {
    /// The default step budget: `1e5 + 5e6 (duration + settle)` trial steps.
    #[must_use]
    pub fn default_max_steps(&self) -> u64 {
        (1e5 + DEFAULT_STEPS_PER_SECOND * (self.duration + self.settle)).min(1e18) as u64
    }

    /// The step budget of this run.
    #[must_use]
    pub fn step_budget(&self) -> u64 {
        self.max_steps.unwrap_or_else(|| self.default_max_steps())
    }

    /// Validate the options; the number of output samples (t = 0 included) of the run.
    ///
    /// # Errors
    /// [`IntegrationError::InvalidOption`] naming the first field out of range.
    pub fn output_samples(&self) -> Result<usize, IntegrationError> {
        let bad = |field: &str, value: f64, allowed: &str| IntegrationError::InvalidOption {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        };
        if !(self.duration.is_finite() && self.duration > 0.0 && self.duration <= 1e5) {
            return Err(bad("duration", self.duration, "finite, > 0 and <= 1e5 s"));
        }
        if !(self.fs.is_finite() && self.fs > 0.0 && self.fs <= 1e8) {
            return Err(bad("fs", self.fs, "finite, > 0 and <= 1e8 Hz"));
        }
        if let Some(dt) = self.dt {
            if !(dt.is_finite() && dt > 0.0 && dt <= self.duration) {
                return Err(bad("dt", dt, "finite, > 0 and <= duration"));
            }
        }
        if !(self.rtol.is_finite() && self.rtol >= 1e-14 && self.rtol <= 1e-1) {
            return Err(bad("rtol", self.rtol, "in [1e-14, 0.1]"));
        }
        if !(self.settle.is_finite() && self.settle >= 0.0 && self.settle <= 1e4) {
            return Err(bad("settle", self.settle, "finite, >= 0 and <= 1e4 s"));
        }
        if self.max_steps == Some(0) {
            return Err(bad("max_steps", 0.0, ">= 1"));
        }
        if let (Method::GAlpha { .. }, Some(dt)) = (self.method, self.dt) {
            // a fixed-step run needs (duration + settle) / dt steps: refuse it before it starts
            let steps = (self.duration + self.settle) / dt;
            if steps > self.step_budget() as f64 {
                return Err(IntegrationError::InvalidOption {
                    field: "dt".into(),
                    value: dt.to_string(),
                    allowed: format!(
                        "a fixed step giving at most max_steps = {} steps over {} s (this one needs {steps:.3e}); raise dt or max_steps",
                        self.step_budget(),
                        self.duration + self.settle
                    ),
                });
            }
        }
        let n_out = (self.duration * self.fs * (1.0 + 1e-12)).floor() + 1.0;
        if n_out > 2e9 {
            return Err(bad("fs", self.fs, "duration x fs below 2e9 samples"));
        }
        Ok(n_out as usize)
    }
}
