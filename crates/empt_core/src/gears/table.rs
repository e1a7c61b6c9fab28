//! Smooth stiffness tables: a natural cubic spline per stretch between kinks, so that a law is
//! smooth (C2) between its kinks and the integrator needs events only at the kinks.

/// Natural cubic spline through `(x[i], y[i])`, `x` increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// second derivatives at the knots
    m: Vec<f64>,
}

impl Spline {
    /// The natural spline (zero curvature at both ends); one point gives a constant, two a line.
    #[must_use]
    pub fn natural(x: Vec<f64>, y: Vec<f64>) -> Spline {
        let n = x.len();
        let mut m = vec![0.0; n];
        if n > 2 {
            // tridiagonal system for the interior second derivatives (Thomas algorithm)
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let (h0, h1) = (x[i] - x[i - 1], x[i + 1] - x[i]);
                let a = h0 / 6.0;
                let b = (h0 + h1) / 3.0;
                let cc = h1 / 6.0;
                let r = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
                let den = b - a * c[i - 1];
                c[i] = cc / den;
                d[i] = (r - a * d[i - 1]) / den;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        Spline { x, y, m }
    }

    /// Value at `x` (the end cubics continue beyond the knots).
    #[must_use]
    pub fn eval(&self, x: f64) -> f64 {
        let n = self.x.len();
        if n == 1 {
            return self.y[0];
        }
        let i = match self.x.partition_point(|&v| v <= x) {
            0 => 0,
            p if p >= n => n - 2,
            p => p - 1,
        };
        let (x0, x1) = (self.x[i], self.x[i + 1]);
        let h = x1 - x0;
        let (a, b) = ((x1 - x) / h, (x - x0) / h);
        a * self.y[i]
            + b * self.y[i + 1]
            + ((a * a * a - a) * self.m[i] + (b * b * b - b) * self.m[i + 1]) * h * h / 6.0
    }

    /// Mean over the knots' span (trapezoid of a fine resampling).
    #[must_use]
    pub fn integral(&self) -> f64 {
        let (a, b) = (self.x[0], *self.x.last().unwrap());
        if b <= a {
            return 0.0;
        }
        let n = 64 * self.x.len();
        let h = (b - a) / n as f64;
        (0..n).map(|i| 0.5 * (self.eval(a + i as f64 * h) + self.eval(a + (i + 1) as f64 * h)) * h).sum()
    }
}

/// A law over an angle cut at `breaks` (the first 0, increasing): one spline per segment,
/// segment `i` from `breaks[i]` to `breaks[i+1]` (the last to `end`).
#[derive(Debug, Clone, PartialEq)]
pub struct Piecewise {
    pub breaks: Vec<f64>,
    pub end: f64,
    pub splines: Vec<Spline>,
}

impl Piecewise {
    /// Value in segment `seg` at the angle `x` reduced to [0, 2 pi): `x` is taken on the turn
    /// nearest the segment (a step may run slightly past a boundary before its event).
    #[inline]
    #[must_use]
    pub fn eval(&self, seg: usize, x: f64) -> f64 {
        let seg = seg.min(self.splines.len() - 1);
        let lo = self.breaks[seg];
        let hi = if seg + 1 < self.breaks.len() { self.breaks[seg + 1] } else { self.end };
        let mid = 0.5 * (lo + hi);
        let two_pi = 2.0 * std::f64::consts::PI;
        let mut xx = x;
        if xx - mid > std::f64::consts::PI {
            xx -= two_pi;
        } else if mid - xx > std::f64::consts::PI {
            xx += two_pi;
        }
        self.splines[seg].eval(xx)
    }

    /// Mean over a full turn `[0, 2 pi)` (segments beyond `end` count as zero).
    #[must_use]
    pub fn mean(&self) -> f64 {
        self.splines.iter().map(Spline::integral).sum::<f64>() / (2.0 * std::f64::consts::PI)
    }

    /// Mean of each segment.
    #[must_use]
    pub fn segment_means(&self) -> Vec<f64> {
        self.splines
            .iter()
            .map(|s| {
                let span = s.x.last().unwrap() - s.x[0];
                if span > 0.0 {
                    s.integral() / span
                } else {
                    s.y[0]
                }
            })
            .collect()
    }
}
