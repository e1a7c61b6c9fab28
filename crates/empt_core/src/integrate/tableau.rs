//! The Runge-Kutta 5(4) tableaux and their dense outputs, and the multiply-add helpers whose
//! rounding ([`madd`]: fused or not, chosen at compile time) every stage loop shares.

/// A 7-stage FSAL explicit Runge-Kutta 5(4) pair with a 4th-order dense output: its tableau
/// and interpolant. [`Rk`](super::rk::Rk) runs any of them through the same stage loops and step control.
pub(super) trait Tableau {
    /// c2..c6 (c7 = 1)
    const C: [f64; 5];
    /// `A[s][j]`: stage s + 2 from k_(j+1); row 5 is the 5th-order solution (b)
    const A: [[f64; 6]; 6];
    /// error weights (5th-order minus embedded 4th-order solution, either sign)
    const E: [f64; 7];
    /// One state's dense-output coefficients from its start and end values and stage rates.
    fn cont<const F: bool>(h: f64, y0: f64, y1: f64, k: [f64; 7]) -> [f64; 4];
    /// One state's dense output at `th` from its start value and coefficients.
    fn eval<const F: bool>(y0: f64, c: [f64; 4], th: f64) -> f64;
}

/// `a b + c`, fused (one rounding) in the variants compiled for FMA (`F`), else as written.
#[inline(always)]
pub(super) fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `sum_j w_j k_j` as a chain of [`madd`] from `w_0 k_0` (without FMA: the plain left-to-right
/// sum).
#[inline(always)]
pub(super) fn dot<const F: bool, const N: usize>(w: &[f64], k: [f64; N]) -> f64 {
    let mut s = w[0] * k[0];
    for j in 1..N {
        s = madd::<F>(w[j], k[j], s);
    }
    s
}

/// Dormand & Prince 5(4) (DOPRI5), with Hairer's dense output.
pub(super) struct Dp5;

impl Tableau for Dp5 {
    const C: [f64; 5] = [1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];
    const A: [[f64; 6]; 6] = [
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
        [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
        [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
    ];
    const E: [f64; 7] =
        [71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0];
    #[inline(always)]
    fn cont<const F: bool>(h: f64, y0: f64, y1: f64, k: [f64; 7]) -> [f64; 4] {
        const D: [f64; 6] = [
            -12715105075.0 / 11282082432.0,
            87487479700.0 / 32700410799.0,
            -10690763975.0 / 1880347072.0,
            701980252875.0 / 199316789632.0,
            -1453857185.0 / 822651844.0,
            69997945.0 / 29380423.0,
        ];
        // Hairer's rcont2..5
        let r2 = y1 - y0;
        let r3 = madd::<F>(h, k[0], -r2);
        [r2, r3, madd::<F>(-h, k[6], r2) - r3, h * dot::<F, 6>(&D, [k[0], k[2], k[3], k[4], k[5], k[6]])]
    }
    #[inline(always)]
    fn eval<const F: bool>(y0: f64, c: [f64; 4], th: f64) -> f64 {
        let th1 = 1.0 - th;
        madd::<F>(th, madd::<F>(th1, madd::<F>(th, madd::<F>(th1, c[3], c[2]), c[1]), c[0]), y0)
    }
}

/// Tsitouras 5(4) (Tsit5; Comput. Math. Appl. 62 (2011) 770), with his free 4th-order
/// interpolant. Coefficients as in OrdinaryDiffEq's and diffrax's Tsit5.
pub(super) struct Ts5;

impl Tableau for Ts5 {
    const C: [f64; 5] = [0.161, 0.327, 0.9, 0.9800255409045097, 1.0];
    const A: [[f64; 6]; 6] = [
        [0.161, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-0.008480655492356989, 0.335480655492357, 0.0, 0.0, 0.0, 0.0],
        [2.897153057105493, -6.359448489975075, 4.3622954328695815, 0.0, 0.0, 0.0],
        [5.325864828439257, -11.748883564062828, 7.4955393428898365, -0.09249506636175525, 0.0, 0.0],
        [5.86145544294642, -12.92096931784711, 8.159367898576159, -0.071584973281401, -0.028269050394068383, 0.0],
        [0.09646076681806523, 0.01, 0.4798896504144996, 1.379008574103742, -3.290069515436081, 2.324710524099774],
    ];
    const E: [f64; 7] = [
        -0.00178001105222577714,
        -0.0008164344596567469,
        0.007880878010261995,
        -0.1447110071732629,
        0.5823571654525552,
        -0.45808210592918697,
        0.015151515151515152,
    ];
    #[inline(always)]
    fn cont<const F: bool>(h: f64, y0: f64, y1: f64, k: [f64; 7]) -> [f64; 4] {
        // b_i(th) = r_i1 th + r_i2 th^2 + r_i3 th^3 + r_i4 th^4 (r_11 = 1, r_i1 = 0 otherwise)
        const R2: [f64; 7] = [
            -2.763706197274826,
            0.13169999999999998,
            3.9302962368947516,
            -12.411077166933676,
            37.50931341651104,
            -27.896526289197286,
            1.5,
        ];
        const R3: [f64; 7] = [
            2.9132554618219126,
            -0.2234,
            -5.941033872131505,
            30.33818863028232,
            -88.1789048947664,
            65.09189467479366,
            -4.0,
        ];
        let (c1, c2, c3) = (h * k[0], h * dot::<F, 7>(&R2, k), h * dot::<F, 7>(&R3, k));
        // the th^4 coefficient from the end value (sum b_i(1) = b): the interpolant ends on y1
        [c1, c2, c3, (y1 - y0) - c1 - c2 - c3]
    }
    #[inline(always)]
    fn eval<const F: bool>(y0: f64, c: [f64; 4], th: f64) -> f64 {
        madd::<F>(th, madd::<F>(th, madd::<F>(th, madd::<F>(th, c[3], c[2]), c[1]), c[0]), y0)
    }
}
