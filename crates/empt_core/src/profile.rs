//! Speed profiles: constant, ramp (the 300 -> 2400 rpm run-up of §5.2.5.1), table.
//!
//! A profile gives the nominal speed `w(t)` (rad/s), its integral `phi(t)` (rad, exact) and its
//! derivative. The nominal angle is what the simulation subtracts from every DOF, so it is
//! integrated in closed form, never numerically.

use crate::error::{check_nonneg, check_positive, check_range, ModelError};
use crate::spec::Profile;

const RPM: f64 = std::f64::consts::PI / 30.0;

/// A validated, piecewise-linear speed profile in rad/s.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedProfile {
    /// breakpoints (s), increasing; speed is linear between them and constant outside
    t: Vec<f64>,
    /// speed at the breakpoints (rad/s)
    w: Vec<f64>,
    /// phi at the breakpoints
    phi: Vec<f64>,
}

impl SpeedProfile {
    pub fn constant(w: f64) -> Self {
        Self { t: vec![0.0], w: vec![w], phi: vec![0.0] }
    }

    /// The constant speed `w` from `t0` on, the angle `phi0` at `t0` (a speed held from an
    /// instant of a run on: the nominal angle stays continuous there). Read only at `t >= t0`.
    #[must_use]
    pub fn held(t0: f64, phi0: f64, w: f64) -> Self {
        Self { t: vec![t0], w: vec![w], phi: vec![phi0] }
    }

    /// Build from the description; `field` is the path used in errors.
    pub fn from_spec(p: &Profile, field: &str) -> Result<Self, ModelError> {
        let (t, w) = match p {
            Profile::Constant { rpm } => {
                check_range(&format!("{field}.rpm"), *rpm, -1e6, 1e6)?;
                (vec![0.0], vec![rpm * RPM])
            }
            Profile::Ramp { from_rpm, to_rpm, start, duration } => {
                check_range(&format!("{field}.from_rpm"), *from_rpm, -1e6, 1e6)?;
                check_range(&format!("{field}.to_rpm"), *to_rpm, -1e6, 1e6)?;
                check_nonneg(&format!("{field}.start"), *start)?;
                check_positive(&format!("{field}.duration"), *duration)?;
                (vec![*start, start + duration], vec![from_rpm * RPM, to_rpm * RPM])
            }
            Profile::Table { t, rpm } => {
                if t.is_empty() || t.len() != rpm.len() {
                    return Err(ModelError::InvalidParameter {
                        field: format!("{field}.rpm"),
                        value: rpm.len() as f64,
                        allowed: format!("same non-zero length as `{field}.t` ({})", t.len()),
                    });
                }
                for (i, (&ti, &ri)) in t.iter().zip(rpm).enumerate() {
                    check_range(&format!("{field}.t[{i}]"), ti, 0.0, f64::INFINITY)?;
                    check_range(&format!("{field}.rpm[{i}]"), ri, -1e6, 1e6)?;
                    if i > 0 && ti <= t[i - 1] {
                        return Err(ModelError::InvalidParameter {
                            field: format!("{field}.t[{i}]"),
                            value: ti,
                            allowed: format!("> t[{}] = {} (strictly increasing)", i - 1, t[i - 1]),
                        });
                    }
                }
                (t.clone(), rpm.iter().map(|r| r * RPM).collect())
            }
        };
        let mut phi = vec![0.0; t.len()];
        // phi(0) = 0: before the first breakpoint the speed is w[0]
        phi[0] = w[0] * t[0];
        for i in 1..t.len() {
            phi[i] = phi[i - 1] + 0.5 * (w[i] + w[i - 1]) * (t[i] - t[i - 1]);
        }
        Ok(Self { t, w, phi })
    }

    /// Nominal angle, speed and acceleration at `t` with one segment lookup.
    #[must_use]
    #[inline(always)]
    pub fn state(&self, t: f64) -> (f64, f64, f64) {
        // past the last breakpoint (a constant speed, the end of a ramp) is the common case:
        // one comparison
        let last = self.t.len() - 1;
        if t >= self.t[last] {
            return (self.phi[last] + self.w[last] * (t - self.t[last]), self.w[last], 0.0);
        }
        // otherwise the segment i with t[i] <= t < t[i+1], or before the first breakpoint
        let i = match self.t.partition_point(|&ti| ti <= t) {
            0 => return (self.w[0] * t, self.w[0], 0.0),
            i => i - 1,
        };
        let dt = t - self.t[i];
        let a = (self.w[i + 1] - self.w[i]) / (self.t[i + 1] - self.t[i]);
        (self.phi[i] + self.w[i] * dt + 0.5 * a * dt * dt, self.w[i] + a * dt, a)
    }

    /// Nominal speed (rad/s).
    #[must_use]
    #[inline]
    pub fn speed(&self, t: f64) -> f64 {
        self.state(t).1
    }

    /// Nominal angular acceleration (rad/s^2).
    #[must_use]
    pub fn accel(&self, t: f64) -> f64 {
        self.state(t).2
    }

    /// Nominal angle (rad), the exact integral of [`Self::speed`] from 0.
    #[must_use]
    #[inline]
    pub fn angle(&self, t: f64) -> f64 {
        self.state(t).0
    }

    /// Breakpoints where the acceleration jumps (events for the integrator).
    #[must_use]
    pub fn breakpoints(&self) -> &[f64] {
        if self.t.len() > 1 {
            &self.t
        } else {
            &[]
        }
    }

    /// Speed at t = 0 (rad/s): the operating point the simulation starts from.
    #[must_use]
    pub fn initial_speed(&self) -> f64 {
        self.speed(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_angle_is_integral_of_speed() {
        let p = SpeedProfile::from_spec(
            &Profile::Ramp { from_rpm: 300.0, to_rpm: 2400.0, start: 1.0, duration: 2.0 },
            "speed",
        )
        .unwrap();
        // trapezoid area: 1 s at 300 rpm + 2 s averaging 1350 rpm + 1 s at 2400 rpm
        let expect = (300.0 * 1.0 + 1350.0 * 2.0 + 2400.0 * 1.0) * RPM;
        assert!((p.angle(4.0) - expect).abs() < 1e-9 * expect);
        assert!((p.speed(2.0) - 1350.0 * RPM).abs() < 1e-12);
    }
}
