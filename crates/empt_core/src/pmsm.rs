//! Permanent-magnet synchronous machine, Park dq model (thesis 2.9-2.14, 5.1-5.2).
//!
//! Conventions (docs/model.md): motor convention (positive torque drives), amplitude-invariant
//! Park transform with q leading d, flux states
//! `lq' = v_q - r_s lq/L_q - w_r ld`, `ld' = v_d - r_s (ld - lambda_f)/L_d + w_r lq` (5.1),
//! `i_q = lq/L_q`, `i_d = (ld - lambda_f)/L_d` (5.2), `w_r = p w_m` with `p` pole pairs, and the
//! torque with the typo of (2.10) corrected: `T_e = 3/2 p [lambda_f i_q + (L_d - L_q) i_d i_q]`.

use crate::error::ModelError;
use std::f64::consts::PI;

/// Electrical parameters of a PMSM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PmsmParams {
    pub pole_pairs: f64,
    pub rs: f64,
    pub ld: f64,
    pub lq: f64,
    pub flux: f64,
}

impl PmsmParams {
    /// Electromagnetic torque (N.m), motor convention. (2.10), corrected.
    #[must_use]
    pub fn torque(&self, i_d: f64, i_q: f64) -> f64 {
        1.5 * self.pole_pairs * (self.flux * i_q + (self.ld - self.lq) * i_d * i_q)
    }

    /// Currents from flux states (5.2).
    #[must_use]
    pub fn currents(&self, lambda_d: f64, lambda_q: f64) -> (f64, f64) {
        ((lambda_d - self.flux) / self.ld, lambda_q / self.lq)
    }

    /// [`Self::flux_rates`] with the currents already known (`rs i_d` for `rs (lambda_d - psi) /
    /// L_d`): one division fewer in the right-hand side.
    #[must_use]
    #[inline]
    pub fn flux_rates_at(
        &self,
        lambda_d: f64,
        lambda_q: f64,
        i_d: f64,
        i_q: f64,
        v_d: f64,
        v_q: f64,
        w_r: f64,
    ) -> (f64, f64) {
        (v_d - self.rs * i_d + w_r * lambda_q, v_q - self.rs * i_q - w_r * lambda_d)
    }

    /// Flux derivatives (5.1) for dq voltages and electrical speed `w_r`.
    #[must_use]
    pub fn flux_rates(&self, lambda_d: f64, lambda_q: f64, v_d: f64, v_q: f64, w_r: f64) -> (f64, f64) {
        let (i_d, i_q) = self.currents(lambda_d, lambda_q);
        self.flux_rates_at(lambda_d, lambda_q, i_d, i_q, v_d, v_q, w_r)
    }

    /// Steady currents of the generator into a star resistor `r_load` per phase at mechanical
    /// speed `w_m` (`v_dq = -R_L i_dq`).
    #[must_use]
    pub fn resistive_steady_currents(&self, r_load: f64, w_m: f64) -> (f64, f64) {
        let wr = self.pole_pairs * w_m;
        let rt = r_load + self.rs;
        // 0 = -rt i_q - wr (L_d i_d + lambda_f);  0 = -rt i_d + wr L_q i_q
        let i_q = -wr * self.flux * rt / (rt * rt + wr * wr * self.ld * self.lq);
        let i_d = wr * self.lq * i_q / rt;
        (i_d, i_q)
    }

    /// Steady electromagnetic torque into a resistor (negative: braking).
    #[must_use]
    pub fn resistive_steady_torque(&self, r_load: f64, w_m: f64) -> f64 {
        let (i_d, i_q) = self.resistive_steady_currents(r_load, w_m);
        self.torque(i_d, i_q)
    }

    /// Load resistance absorbing `torque` (> 0, N.m) at `w_m`, on the high-resistance branch
    /// (the bank's: the low-resistance solution is a near short-circuit).
    ///
    /// # Errors
    /// [`ModelError::SteadyState`] when the torque exceeds what any resistance can absorb.
    pub fn resistance_for_torque(&self, torque: f64, w_m: f64) -> Result<f64, ModelError> {
        if w_m.abs() < 1e-9 {
            return Err(ModelError::SteadyState {
                message: "a resistive load needs a non-zero operating speed".into(),
            });
        }
        let f = |log_r: f64| -self.resistive_steady_torque(log_r.exp(), w_m) * w_m.signum();
        // |T| rises then falls with R: find the peak by golden section over ln R
        let (mut a, mut b) = ((1e-6f64).ln(), (1e9f64).ln());
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..200 {
            let c = b - g * (b - a);
            let d = a + g * (b - a);
            if f(c) > f(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let peak = 0.5 * (a + b);
        let t_max = f(peak);
        if torque > t_max {
            return Err(ModelError::SteadyState {
                message: format!(
                    "load torque {torque} N.m exceeds the largest torque a resistive load can draw at {:.1} rpm ({t_max:.3} N.m)",
                    w_m * 30.0 / PI
                ),
            });
        }
        let (mut lo, mut hi) = (peak, (1e12f64).ln());
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > torque {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok((0.5 * (lo + hi)).exp())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn testbed() -> PmsmParams {
        PmsmParams { pole_pairs: 2.0, rs: 1.28, ld: 0.039, lq: 0.1604, flux: 0.66 }
    }

    #[test]
    fn condition_one_load_resistance() {
        // docs/model.md §3, "Load generator into the resistive bank": 600 rpm, 12.1 N.m ->
        // 16.69 ohm, i_q -3.534 A, i_d -3.964 A
        let m = testbed();
        let w = 600.0 * PI / 30.0;
        let r = m.resistance_for_torque(12.1, w).unwrap();
        assert!((r - 16.69).abs() < 0.01, "{r}");
        let (i_d, i_q) = m.resistive_steady_currents(r, w);
        assert!((i_q + 3.534).abs() < 2e-3 && (i_d + 3.964).abs() < 2e-3, "{i_d} {i_q}");
    }
}
