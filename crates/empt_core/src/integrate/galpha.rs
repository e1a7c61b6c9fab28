//! The implicit first-order generalized-alpha stepper (Jansen, Whiting & Hulbert 2000): Newton
//! on the stage rate with a Jacobian per mode pattern and an LU factorisation per (mode
//! pattern, step size), both cached; cubic Hermite dense output on the end values and rates.

use super::{Projection, Stats, Stepper};
use crate::dynamics::{Dynamics, Modes};
use crate::error::{EmptError, IntegrationError};
use nalgebra::{DMatrix, DVector};
use std::collections::HashMap;

/// Cubic Hermite basis at `th`: weights of the start value, start rate x h, end value and end
/// rate x h.
fn hermite(th: f64) -> [f64; 4] {
    let th1 = 1.0 - th;
    [(1.0 + 2.0 * th) * th1 * th1, th * th1 * th1, th * th * (3.0 - 2.0 * th), th * th * (th - 1.0)]
}

pub(super) struct GAlpha {
    am: f64,
    af: f64,
    gamma: f64,
    ydot: Vec<f64>,
    z: Vec<f64>,
    ynew: Vec<f64>,
    y1: Vec<f64>,
    yaf: Vec<f64>,
    fv: Vec<f64>,
    res: DVector<f64>,
    jac: DMatrix<f64>,
    jac_valid: bool,
    /// factorisations by (mode pattern, step size bits)
    cache: HashMap<(Modes, u64), nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    jac_cache: HashMap<Modes, DMatrix<f64>>,
    h: f64,
    h_used: f64,
    tol: Vec<f64>,
    factorizations: u64,
    jacobians: u64,
}

impl GAlpha {
    pub(super) fn new(n: usize, rho: f64, h: f64, rtol: f64, abs: &[f64]) -> Self {
        let am = 0.5 * (3.0 - rho) / (1.0 + rho);
        let af = 1.0 / (1.0 + rho);
        GAlpha {
            am,
            af,
            gamma: 0.5 + am - af,
            ydot: vec![0.0; n],
            z: vec![0.0; n],
            ynew: vec![0.0; n],
            y1: vec![0.0; n],
            yaf: vec![0.0; n],
            fv: vec![0.0; n],
            res: DVector::zeros(n),
            jac: DMatrix::zeros(n, n),
            jac_valid: false,
            cache: HashMap::new(),
            jac_cache: HashMap::new(),
            h,
            h_used: h,
            tol: abs.iter().map(|a| a * rtol * 1e-3).collect(),
            factorizations: 0,
            jacobians: 0,
        }
    }

    fn jacobian(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]) {
        if let Some(j) = self.jac_cache.get(&dy.modes) {
            self.jac.copy_from(j);
            self.jac_valid = true;
            return;
        }
        let n = y.len();
        let mut yp = y.to_vec();
        let mut f0 = vec![0.0; n];
        let mut f1 = vec![0.0; n];
        dy.rhs(t, y, &mut f0);
        for j in 0..n {
            let d = 1e-7 * (y[j].abs() + self.tol[j] * 1e9);
            yp[j] = y[j] + d;
            dy.rhs(t, &yp, &mut f1);
            yp[j] = y[j];
            for i in 0..n {
                self.jac[(i, j)] = (f1[i] - f0[i]) / d;
            }
        }
        self.jacobians += 1;
        self.jac_valid = true;
        if self.jac_cache.len() > 256 {
            self.jac_cache.clear();
        }
        self.jac_cache.insert(dy.modes.clone(), self.jac.clone());
    }
}

impl Stepper for GAlpha {
    fn proposed(&self) -> f64 {
        self.h
    }
    fn try_step(&mut self, dy: &mut Dynamics, t: f64, y: &[f64], h: f64, _limited: bool) -> Result<bool, EmptError> {
        let n = y.len();
        if !self.jac_valid {
            self.jacobian(dy, t, y);
        }
        let key = (dy.modes.clone(), h.to_bits());
        if !self.cache.contains_key(&key) {
            let m = DMatrix::<f64>::identity(n, n) * self.am - &self.jac * (self.af * self.gamma * h);
            if self.cache.len() > 512 {
                self.cache.clear();
            }
            self.cache.insert(key.clone(), m.lu());
            self.factorizations += 1;
        }
        self.z.copy_from_slice(&self.ydot);
        let (am, af, g) = (self.am, self.af, self.gamma);
        let mut converged = false;
        for _it in 0..12 {
            for i in 0..n {
                self.y1[i] = y[i] + h * ((1.0 - g) * self.ydot[i] + g * self.z[i]);
                self.yaf[i] = y[i] + af * (self.y1[i] - y[i]);
            }
            dy.rhs(t + af * h, &self.yaf, &mut self.fv);
            for i in 0..n {
                self.res[i] = -((1.0 - am) * self.ydot[i] + am * self.z[i] - self.fv[i]);
            }
            let lu = &self.cache[&key];
            if !lu.solve_mut(&mut self.res) {
                return Err(IntegrationError::NewtonFailed { t, h }.into());
            }
            let mut worst: f64 = 0.0;
            for i in 0..n {
                self.z[i] += self.res[i];
                worst = worst.max((h * g * self.res[i]).abs() / self.tol[i]);
            }
            if !worst.is_finite() {
                break;
            }
            if worst < 1.0 {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(IntegrationError::NewtonFailed { t, h }.into());
        }
        for i in 0..n {
            self.ynew[i] = y[i] + h * ((1.0 - g) * self.ydot[i] + g * self.z[i]);
        }
        self.h_used = h;
        Ok(true)
    }
    fn y_new(&self) -> &[f64] {
        &self.ynew
    }
    fn interpolate(&self, y: &[f64], th: f64, out: &mut [f64]) {
        // cubic Hermite on the end values and (algorithmic) rates
        let h = self.h_used;
        let [h00, h10, h01, h11] = hermite(th);
        for i in 0..y.len() {
            out[i] = h00 * y[i] + h10 * h * self.ydot[i] + h01 * self.ynew[i] + h11 * h * self.z[i];
        }
    }
    fn interpolate_some(&self, y: &[f64], th: f64, idx: &[usize], out: &mut [f64]) {
        let h = self.h_used;
        let [h00, h10, h01, h11] = hermite(th);
        for &i in idx {
            out[i] = h00 * y[i] + h10 * h * self.ydot[i] + h01 * self.ynew[i] + h11 * h * self.z[i];
        }
    }
    fn project(&self, y: &[f64], w: &[(usize, f64)]) -> Projection {
        let h = self.h_used;
        let mut p = [0.0; 5];
        for &(j, c) in w {
            p[0] += c * y[j];
            p[1] += c * h * self.ydot[j];
            p[2] += c * self.ynew[j];
            p[3] += c * h * self.z[j];
        }
        Projection::Poly(p)
    }
    fn eval_projected(&self, p: &Projection, th: f64) -> f64 {
        let Projection::Poly(p) = p else { return f64::NAN };
        let [h00, h10, h01, h11] = hermite(th);
        h00 * p[0] + h10 * p[1] + h01 * p[2] + h11 * p[3]
    }
    fn accept(&mut self) {
        std::mem::swap(&mut self.ydot, &mut self.z);
    }
    fn reset(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]) {
        // a discontinuity: restart the algorithmic rate from the equations, new Jacobian
        dy.rhs(t, y, &mut self.ydot);
        self.jac_valid = false;
    }
    fn stats(&self, s: &mut Stats) {
        s.factorizations = self.factorizations;
        s.jacobians = self.jacobians;
    }
}
