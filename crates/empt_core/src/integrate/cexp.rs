//! `e^{z}` for arrays of complex `z = x + i y`, four at a time, for the exponential method's
//! modal propagators (one per mode at every trial step, sample cache and root probe).
//!
//! `e^x` by the reduction `x = n ln 2 + r` (`|r| <= ln 2 / 2`, Cody-Waite with a two-part
//! `ln 2`) and the Taylor series of `e^r` to `r^13` (truncation below 5e-18); `cos y`, `sin y`
//! by `y = k pi/2 + r` (`|r| <= pi/4`, three-part `pi/2` as in fdlibm, exact for
//! `|y| < 2^19 pi`) and their Taylor series to `r^16` and `r^15` (below 1e-17), the quadrant
//! from `k mod 4`. The lanes are plain `f64` arithmetic with no branch (Rust does not contract
//! into FMA): the build for AVX2 chosen at run time gives the same bits as the portable one,
//! so results do not depend on the CPU. A group of four with an `x` outside `[-708, 709]` or a
//! `|y|` above `1e5` (or a NaN) takes `exp` and `sin_cos` of the standard library instead.
//!
//! Accuracy: within 5e-16 of `exp` and `sin_cos` (themselves within half an ulp) relative to
//! the modulus, about two units in the last place (unit-tested).

const LANES: usize = 4;
/// `1.5 x 2^52`: adding it rounds a double of modulus below `2^51` to an integer, whose value
/// sits in the low bits of the sum's representation.
const SHIFTER: f64 = 6_755_399_441_055_744.0;
const LOG2E: f64 = std::f64::consts::LOG2_E;
/// `ln 2` in two parts, the first with 11 trailing zero bits (exact products with `|n| <= 2^11`)
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
/// `pi / 2` in three parts of 33 bits (fdlibm's `pio2_1`, `pio2_2`, `pio2_3`)
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;

/// `1 / k!` for `k = 0..=16`.
const INV_FACT: [f64; 17] = {
    let mut c = [1.0; 17];
    let mut k = 1;
    let mut f = 1.0;
    while k < 17 {
        f *= k as f64;
        c[k] = 1.0 / f;
        k += 1;
    }
    c
};

/// `e^{x + i y}` of four lanes, as `(re, im)`, every lane in range (see the module).
#[inline(always)]
fn lanes(x: [f64; LANES], y: [f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
    let (mut re, mut im) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        // e^x = 2^n e^r
        let t = x[l] * LOG2E + SHIFTER;
        let n = t - SHIFTER;
        let r = (x[l] - n * LN2_HI) - n * LN2_LO;
        let mut p = INV_FACT[13];
        for k in (0..13).rev() {
            p = p * r + INV_FACT[k];
        }
        // 2^n from the integer in the low bits of t (n in [-1022, 1023] here)
        let scale = f64::from_bits(t.to_bits().wrapping_add(1023) << 52);
        let ex = p * scale;
        // cos y, sin y from the quadrant k and r = y - k pi/2
        let u = y[l] * TWO_OVER_PI + SHIFTER;
        let k = u - SHIFTER;
        let r = ((y[l] - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
        let r2 = r * r;
        // sin r = r sum_j (-1)^j r^2j / (2j+1)!, j <= 7; cos r = sum_j (-1)^j r^2j / (2j)!, j <= 8
        let alt = |j: usize, v: f64| if j % 2 == 0 { v } else { -v };
        let mut s = alt(7, INV_FACT[15]);
        for j in (0..7).rev() {
            s = s * r2 + alt(j, INV_FACT[2 * j + 1]);
        }
        let mut c = alt(8, INV_FACT[16]);
        for j in (0..8).rev() {
            c = c * r2 + alt(j, INV_FACT[2 * j]);
        }
        let s = s * r;
        let q = u.to_bits();
        let swap = q & 1 == 1;
        let (sv, cv) = if swap { (c, s) } else { (s, c) };
        // sin: negated in quadrants 2 and 3; cos: in quadrants 1 and 2
        let sv = f64::from_bits(sv.to_bits() ^ ((q & 2) << 62));
        let cv = f64::from_bits(cv.to_bits() ^ (((q + 1) & 2) << 62));
        re[l] = ex * cv;
        im[l] = ex * sv;
    }
    (re, im)
}

#[inline(always)]
fn run(x: &[f64], y: &[f64], re: &mut [f64], im: &mut [f64]) {
    let n = x.len();
    assert!(y.len() == n && re.len() == n && im.len() == n);
    let mut i = 0;
    while i < n {
        let m = LANES.min(n - i);
        let (mut xl, mut yl) = ([0.0; LANES], [0.0; LANES]);
        xl[..m].copy_from_slice(&x[i..i + m]);
        yl[..m].copy_from_slice(&y[i..i + m]);
        let ok = xl.iter().all(|v| (-708.0..=709.0).contains(v)) && yl.iter().all(|v| v.abs() <= 1e5);
        if ok {
            let (r, s) = lanes(xl, yl);
            re[i..i + m].copy_from_slice(&r[..m]);
            im[i..i + m].copy_from_slice(&s[..m]);
        } else {
            for l in i..i + m {
                let (s, c) = y[l].sin_cos();
                let e = x[l].exp();
                (re[l], im[l]) = (e * c, e * s);
            }
        }
        i += m;
    }
}

/// `re + i im = e^{x + i y}` element by element (a build for AVX2 where the CPU has it; the
/// same bits either way).
///
/// # Panics
/// If the four slices differ in length.
pub(super) fn exp_complex(x: &[f64], y: &[f64], re: &mut [f64], im: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn avx2(x: &[f64], y: &[f64], re: &mut [f64], im: &mut [f64]) {
            run(x, y, re, im);
        }
        // SAFETY: the CPU has AVX2 (checked just above)
        return unsafe { avx2(x, y, re, im) };
    }
    run(x, y, re, im);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(x: &[f64], y: &[f64]) -> f64 {
        let (mut re, mut im) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        exp_complex(x, y, &mut re, &mut im);
        let mut portable = (vec![0.0; x.len()], vec![0.0; x.len()]);
        run(x, y, &mut portable.0, &mut portable.1);
        let mut worst: f64 = 0.0;
        for i in 0..x.len() {
            assert_eq!((re[i].to_bits(), im[i].to_bits()), (portable.0[i].to_bits(), portable.1[i].to_bits()));
            let (s, c) = y[i].sin_cos();
            let e = x[i].exp();
            let m = e.max(f64::MIN_POSITIVE);
            worst = worst.max((re[i] - e * c).abs() / m).max((im[i] - e * s).abs() / m);
        }
        worst
    }

    #[test]
    fn the_lanes_agree_with_exp_and_sin_cos() {
        // a spread of moduli and phases, the quadrant boundaries, zero and tiny arguments
        let mut x = vec![];
        let mut y = vec![];
        let mut v = 0.123_456_789_f64;
        for k in 0..40_000 {
            v = (v * 3.987_654_321 + 0.314_159).fract();
            x.push(-700.0 + 1400.0 * v * v * if k % 3 == 0 { 0.01 } else { 1.0 });
            y.push((v - 0.5) * if k % 2 == 0 { 200.0 } else { 2e5 });
        }
        for k in -40..=40 {
            let q = f64::from(k) * std::f64::consts::FRAC_PI_2;
            x.extend([0.0, 1e-300, -1e-17]);
            y.extend([q, q.next_up(), q.next_down()]);
        }
        x.extend([0.0, 0.0, 5e-324, -0.0]);
        y.extend([0.0, -0.0, 1e-310, 3.0]);
        let worst = check(&x, &y);
        assert!(worst < 5e-16, "{worst:e}");
    }

    #[test]
    fn out_of_range_lanes_take_the_library_functions() {
        let x = [-800.0, 1.0, 710.0, f64::NAN, 0.5];
        let y = [1.0, 2e6, 0.0, 0.0, f64::INFINITY];
        let (mut re, mut im) = ([0.0; 5], [0.0; 5]);
        exp_complex(&x, &y, &mut re, &mut im);
        assert_eq!(re[0], 0.0);
        assert!((re[1] - 1f64.exp() * 2e6f64.cos()).abs() < 1e-15);
        assert!(re[2].is_infinite() && re[3].is_nan() && re[4].is_nan());
    }
}
