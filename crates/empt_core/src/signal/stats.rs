//! Special functions for detection statistics: `ln Gamma`, the regularized incomplete beta
//! function and the survival function of Snedecor's F distribution.
//!
//! `ln_gamma`: Lanczos approximation (g = 7, 9 coefficients, |rel. error| < 1e-14 for x > 0.5,
//! reflection below). `inc_beta`: the continued fraction of Numerical Recipes (`betacf`,
//! modified Lentz), evaluated on the side of `x = (a+1)/(a+b+2)` where it converges fast, with
//! the symmetry `I_x(a,b) = 1 - I_{1-x}(b,a)` on the other side.

use std::f64::consts::PI;

const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// `ln Gamma(x)` for `x > 0`.
#[must_use]
pub fn ln_gamma(x: f64) -> f64 {
    if x < 0.5 {
        // Gamma(x) Gamma(1-x) = pi / sin(pi x)
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = LANCZOS[0];
    let t = x + 7.5;
    for (i, c) in LANCZOS.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction for `I_x(a, b)` (NR `betacf`), modified Lentz.
fn betacf(a: f64, b: f64, x: f64) -> f64 {
    const MAXIT: usize = 10_000;
    const EPS: f64 = 1e-16;
    const FPMIN: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < FPMIN {
        d = FPMIN;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..=MAXIT {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < FPMIN {
            d = FPMIN;
        }
        c = 1.0 + aa / c;
        if c.abs() < FPMIN {
            c = FPMIN;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < FPMIN {
            d = FPMIN;
        }
        c = 1.0 + aa / c;
        if c.abs() < FPMIN {
            c = FPMIN;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

/// Regularized incomplete beta function `I_x(a, b)`, `a, b > 0`, `0 <= x <= 1` (NaN outside).
#[must_use]
pub fn inc_beta(a: f64, b: f64, x: f64) -> f64 {
    if !(a > 0.0 && b > 0.0 && (0.0..=1.0).contains(&x)) {
        return f64::NAN;
    }
    if x == 0.0 {
        return 0.0;
    }
    if x == 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (-x).ln_1p();
    if x < (a + 1.0) / (a + b + 2.0) {
        (ln_front.exp() * betacf(a, b, x) / a).clamp(0.0, 1.0)
    } else {
        (1.0 - ln_front.exp() * betacf(b, a, 1.0 - x) / b).clamp(0.0, 1.0)
    }
}

/// Survival function `P(F > f)` of the F distribution with `(d1, d2)` degrees of freedom:
/// `I_{d2/(d2 + d1 f)}(d2/2, d1/2)`.
#[must_use]
pub fn f_sf(f: f64, d1: f64, d2: f64) -> f64 {
    if f.is_nan() || !(d1 > 0.0 && d2 > 0.0) {
        return f64::NAN;
    }
    if f <= 0.0 {
        return 1.0;
    }
    if f.is_infinite() {
        return 0.0;
    }
    // 1 - I_{d1 f/(d1 f + d2)}(d1/2, d2/2), written without the cancellation for large f
    let x = d2 / (d2 + d1 * f);
    inc_beta(0.5 * d2, 0.5 * d1, x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `I_x(a, b)` for integer `a, b`: `sum_{j=a}^{a+b-1} C(a+b-1, j) x^j (1-x)^{a+b-1-j}`.
    fn inc_beta_binomial(a: u32, b: u32, x: f64) -> f64 {
        let n = a + b - 1;
        let mut s = 0.0;
        for j in a..=n {
            let lc = ln_gamma(f64::from(n) + 1.0) - ln_gamma(f64::from(j) + 1.0) - ln_gamma(f64::from(n - j) + 1.0);
            s += (lc + f64::from(j) * x.ln() + f64::from(n - j) * (1.0 - x).ln()).exp();
        }
        s
    }

    #[test]
    fn ln_gamma_known_values() {
        // ln Gamma(n) = ln (n-1)!
        let mut lf = 0.0_f64;
        for n in 1..60u32 {
            if n > 1 {
                lf += f64::from(n - 1).ln();
            }
            assert!((ln_gamma(f64::from(n)) - lf).abs() < 1e-13 * lf.abs().max(1.0), "n={n}");
        }
        // Gamma(1/2) = sqrt(pi)
        assert!((ln_gamma(0.5) - 0.5 * PI.ln()).abs() < 1e-14);
        assert!((ln_gamma(1.5) - (0.5 * PI.sqrt()).ln()).abs() < 1e-14);
    }

    #[test]
    fn inc_beta_matches_binomial_sums_and_closed_forms() {
        for &(a, b) in &[(1u32, 1u32), (2, 3), (5, 2), (10, 10), (40, 7), (150, 12), (400, 20)] {
            for &x in &[1e-3, 0.05, 0.2, 0.5, 0.8, 0.95, 0.999] {
                let want = inc_beta_binomial(a, b, x);
                let got = inc_beta(f64::from(a), f64::from(b), x);
                assert!((got - want).abs() < 1e-12 * want.max(1e-300) + 1e-15, "a={a} b={b} x={x}: {got} vs {want}");
            }
        }
        // I_x(a, 1) = x^a, I_x(1, b) = 1 - (1-x)^b, I_x(1/2, 1/2) = (2/pi) asin(sqrt x)
        assert!((inc_beta(3.7, 1.0, 0.3) - 0.3f64.powf(3.7)).abs() < 1e-14);
        assert!((inc_beta(1.0, 2.5, 0.3) - (1.0 - 0.7f64.powf(2.5))).abs() < 1e-14);
        assert!((inc_beta(0.5, 0.5, 0.3) - 2.0 / PI * 0.3f64.sqrt().asin()).abs() < 1e-13);
    }

    #[test]
    fn f_survival_known_values() {
        // F(2, 2): sf(f) = 1 / (1 + f)
        for f in [0.1, 1.0, 3.0, 50.0] {
            assert!((f_sf(f, 2.0, 2.0) - 1.0 / (1.0 + f)).abs() < 1e-14);
        }
        // F(2, d2): sf(f) = (1 + 2 f / d2)^(-d2/2)
        for (f, d2) in [(0.5_f64, 10.0_f64), (2.0, 40.0), (4.0, 300.0)] {
            let want = (1.0 + 2.0 * f / d2).powf(-d2 / 2.0);
            assert!((f_sf(f, 2.0, d2) - want).abs() < 1e-13 * want, "{f} {d2}");
        }
        // F(2L, 2M) tail by the binomial sum: sf = I_{M/(M+L f)}(M, L)
        for (l, m, f) in [(10u32, 160u32, 1.83), (5, 50, 0.7), (20, 400, 1.6)] {
            let x = f64::from(m) / (f64::from(m) + f64::from(l) * f);
            let want = inc_beta_binomial(m, l, x);
            let got = f_sf(f, 2.0 * f64::from(l), 2.0 * f64::from(m));
            assert!((got - want).abs() < 1e-12 * want, "{l} {m} {f}: {got} vs {want}");
        }
        // f.sf(3, 4, 10): d1 = 4, d2 = 10 -> I_{5/11}(5, 2) = 6 x^5 (1-x) + x^6 = x^5 (6 - 5x)
        // at x = 5/11: (5/11)^5 x 41/11 = 0.0723232...
        let want = 3125.0 / 161_051.0 * 41.0 / 11.0;
        assert!((f_sf(3.0, 4.0, 10.0) - want).abs() < 1e-15, "{} vs {want}", f_sf(3.0, 4.0, 10.0));
    }
}
