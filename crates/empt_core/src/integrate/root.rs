//! Locating events inside a step: every event function a trial step passed, evaluated on the
//! step's dense output, and the earliest root among them (Illinois regula falsi).

use super::{combination, Stepper};
use crate::dynamics::{Dynamics, EventFn};

/// An event function passed by a trial step, ready for the root finder: where to search it
/// first, and for a linear one ([`Dynamics::linear_event`]) its values and rates at the step's
/// ends (from the end states: the function's `q` are free DOFs, its rate the same weights on
/// the speeds).
#[derive(Clone, Copy)]
struct Located {
    est: f64,
    ev: EventFn,
    ends: Option<([f64; 2], [f64; 2])>,
}

/// The root finder's buffers, kept from step to step (a located switch allocates nothing).
#[derive(Default)]
pub(super) struct RootScratch {
    /// scratch of the state's length, for the entries a general function reads
    pub(super) ys: Vec<f64>,
    located: Vec<Located>,
    /// the whole state at the root found so far
    at_root: Vec<f64>,
    rate: Vec<(usize, f64)>,
}

impl RootScratch {
    pub(super) fn new(n: usize) -> Self {
        RootScratch { ys: vec![0.0; n], ..Default::default() }
    }
}

/// The earliest root in `(t, t + h]` of the event functions the last trial step from `(t, y)`
/// passed (as `dy.check_step` of that step listed them), on its dense output; `t + h` (or later) if none is found before the step's end.
///
/// A linear function's values and rates at the step's ends come from the end states; only the
/// one searched is projected on the dense output (its value and rate, for Newton). Once a root
/// is found, every later function is checked against the state interpolated there once (the
/// other planets of an in-phase stage reach their boundaries at that root too).
pub(super) fn earliest_root(
    stepper: &dyn Stepper,
    dy: &mut Dynamics,
    t: f64,
    y: &[f64],
    h: f64,
    scratch: &mut RootScratch,
) -> f64 {
    let sys: &crate::system::System = dy.sys;
    let profile = &sys.profile;
    let nf = sys.n_free;
    let y1 = stepper.y_new();
    let RootScratch { ys, located, at_root, rate } = scratch;
    // the functions the step passed: the driver's check of this step listed them
    located.clear();
    let ((p0, w0, _), (p1, w1, _)) = (profile.state(t), profile.state(t + h));
    located.extend(dy.last_passed().iter().map(|ev| match dy.linear_event(ev) {
        Some(lin) => {
            let w = lin.weights;
            let f = [lin.value_at(p0, combination(w, y, 0)), lin.value_at(p1, combination(w, y1, 0))];
            let r = [lin.rate_at(w0, combination(w, y, nf)), lin.rate_at(w1, combination(w, y1, nf))];
            // the secant's root: the order to search them in
            let est = if f[1] > f[0] { t + h * (-f[0] / (f[1] - f[0])).clamp(0.0, 1.0) } else { t };
            Located { est, ev: *ev, ends: Some((f, r)) }
        }
        None => Located { est: t + h, ev: *ev, ends: None },
    }));
    located.sort_by(|a, b| a.est.total_cmp(&b.est));
    let mut t_root = t + h;
    // the time at which `at_root` holds the interpolated state (NaN: none yet), and the
    // nominal angle and speed there
    let mut at_root_t = f64::NAN;
    let (mut p_root, mut w_root) = (f64::NAN, f64::NAN);
    for &Located { est, ev, ends } in located.iter() {
        let lin = ends.and_then(|_| dy.linear_event(&ev));
        if t_root < t + h {
            // only the earliest root cuts the step: a function still short of its boundary
            // there crosses later, and a later step finds it
            let v_root = match &lin {
                Some(lin) => {
                    if at_root_t != t_root {
                        at_root.resize(y.len(), 0.0);
                        stepper.interpolate(y, (t_root - t) / h, at_root);
                        at_root_t = t_root;
                        (p_root, w_root, _) = profile.state(t_root);
                    }
                    let v = lin.value_at(p_root, combination(lin.weights, at_root, 0));
                    // one that reached its boundary less than the tolerance before the root
                    // found so far has that root as its own: the cut is past its root by less
                    // than the tolerance, as a search returns it
                    let r = lin.rate_at(w_root, combination(lin.weights, at_root, nf));
                    if v >= 0.0 && r > 0.0 && v < r * root_tol(t_root) {
                        continue;
                    }
                    v
                }
                None => {
                    let idx = dy.event_states(&ev);
                    stepper.interpolate_some(y, (t_root - t) / h, &idx, ys);
                    dy.event_value(&ev, t_root, ys)
                }
            };
            if v_root < 0.0 {
                continue;
            }
        }
        // a linear function by Newton from the root of the cubic through the ends' values and
        // rates, on its projection (value and rate) on the dense output, checked as the
        // bracket would close; Illinois where that does not converge
        let found = match (&lin, ends) {
            (Some(lin), Some(([f0, f1], [r0, r1]))) => {
                let p = stepper.project(y, lin.weights);
                rate.clear();
                rate.extend(lin.weights.iter().map(|&(j, c)| (nf + j, c)));
                let pr = stepper.project(y, rate);
                let g = |tau: f64| {
                    let th = (tau - t) / h;
                    let (phi, w, _) = profile.state(tau);
                    (lin.value_at(phi, stepper.eval_projected(&p, th)), lin.rate_at(w, stepper.eval_projected(&pr, th)))
                };
                let x0 = hermite_root(f0, f1, h * r0, h * r1, (est - t) / h).map_or(est, |s| t + h * s);
                newton(t, t_root, x0, g).or_else(|| {
                    illinois(t, t_root, dy, ys, |tau, _: &mut Dynamics, _: &mut Vec<f64>| {
                        lin.value(profile, tau, stepper.eval_projected(&p, (tau - t) / h))
                    })
                })
            }
            _ => {
                let idx = dy.event_states(&ev);
                illinois(t, t_root, dy, ys, |tau, dy: &mut Dynamics, ys: &mut Vec<f64>| {
                    // only the entries the event function reads are interpolated
                    stepper.interpolate_some(y, (tau - t) / h, &idx, ys);
                    dy.event_value(&ev, tau, ys)
                })
            }
        };
        if let Some(r) = found {
            t_root = t_root.min(r);
        }
    }
    t_root
}

/// The root in `[0, 1]` near `s0` of the cubic with values `f0`, `f1` and slopes `d0`, `d1` at
/// 0 and 1 (Newton from `s0`, at most eight iterations; None if it leaves the interval or the
/// slope vanishes).
fn hermite_root(f0: f64, f1: f64, d0: f64, d1: f64, s0: f64) -> Option<f64> {
    // p(s) = f0 + d0 s + c2 s^2 + c3 s^3
    let c2 = 3.0 * (f1 - f0) - 2.0 * d0 - d1;
    let c3 = 2.0 * (f0 - f1) + d0 + d1;
    let mut s = s0;
    for _ in 0..8 {
        let v = f0 + s * (d0 + s * (c2 + s * c3));
        let dv = d0 + s * (2.0 * c2 + s * 3.0 * c3);
        if !(dv > 0.0) {
            return None;
        }
        let ds = v / dv;
        s -= ds;
        if !(0.0..=1.0).contains(&s) {
            return None;
        }
        if ds.abs() <= 1e-15 {
            break;
        }
    }
    Some(s)
}

/// The time tolerance of a root at `b`: to rounding (see [`illinois`]).
fn root_tol(b: f64) -> f64 {
    1e-15f64.max(4.0 * f64::EPSILON * b.abs())
}

/// Newton's iteration on `g` (value, rate) from `x0` inside `[a, b]`: the root to the
/// tolerance, on its far side, or None (no convergence in 8 steps, a non-positive rate, a
/// root not bracketed to the tolerance).
fn newton(a: f64, b: f64, x0: f64, mut g: impl FnMut(f64) -> (f64, f64)) -> Option<f64> {
    let mut x = x0.clamp(a, b);
    for _ in 0..8 {
        let (v, r) = g(x);
        if !(r > 0.0) || !v.is_finite() {
            return None;
        }
        let xn = (x - v / r).clamp(a, b);
        let tol = root_tol(x);
        if (xn - x).abs() <= tol {
            // the root is within `tol` of `x`, over which the function is linear to rounding:
            // its value and rate at `x` decide the far side of the tolerance bracket, as the
            // Illinois search returns it (past the root by less than `tol`), without a probe
            return if v >= 0.0 && v < r * tol {
                Some(x)
            } else if v < 0.0 && v + r * tol >= 0.0 && x + tol <= b {
                Some(x + tol)
            } else {
                None
            };
        }
        x = xn;
    }
    None
}

/// Illinois (modified regula falsi) root of `f` on [a, b] with f(a) < 0 < f(b) expected.
fn illinois<F>(a: f64, b: f64, dy: &mut Dynamics, ys: &mut Vec<f64>, mut f: F) -> Option<f64>
where
    F: FnMut(f64, &mut Dynamics, &mut Vec<f64>) -> f64,
{
    let (mut a, mut b) = (a, b);
    let mut fa = f(a, dy, ys);
    let mut fb = f(b, dy, ys);
    if fa > 0.0 {
        return Some(a);
    }
    if fb < 0.0 {
        return None;
    }
    // to rounding: the step is cut at the root, and a switch late by even 5e-11 s (half the
    // simultaneity window, tried) leaves an error of ~1.5e-6 of the mesh-force ripple on the
    // testbed at rtol 1e-11, against 6e-10 at this tolerance
    let tol = root_tol(b);
    let mut side = 0;
    for _ in 0..100 {
        if b - a <= tol {
            break;
        }
        let c = if fb != fa { (a * fb - b * fa) / (fb - fa) } else { 0.5 * (a + b) };
        let c = c.clamp(a, b);
        let fc = f(c, dy, ys);
        if fc >= 0.0 {
            b = c;
            fb = fc;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
            // the secant of a nearly linear event function lands within the tolerance: close
            // the bracket from the other side with one probe
            if b - a > tol && f(c - tol, dy, ys) < 0.0 {
                break;
            }
        } else {
            a = c;
            fa = fc;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
            if b - a > tol {
                let fp = f(c + tol, dy, ys);
                if fp >= 0.0 {
                    b = c + tol;
                    break;
                }
            }
        }
    }
    // the far side of the bracket: the event is reached at the end of the redone step
    Some(b)
}

#[cfg(test)]
mod tests {
    use super::{hermite_root, newton, root_tol};

    #[test]
    fn newton_returns_the_far_side_of_the_tolerance_bracket() {
        // increasing functions with known roots: a line, a cubic, a sine (as a switch angle
        // with vibration on it); from starts on either side
        let cases: [(f64, fn(f64) -> (f64, f64)); 3] = [
            (0.7, |x| (3.0 * (x - 0.7), 3.0)),
            (0.25, |x| ((x - 0.25) * (1.0 + x * x), (1.0 + x * x) + 2.0 * x * (x - 0.25))),
            (0.0, |x| (x + 0.2 * (x * 40.0).sin() / 40.0, 1.0 + 0.2 * (x * 40.0).cos())),
        ];
        for (root, g) in cases {
            for x0 in [root - 1e-3, root - 1e-9, root, root + 1e-9, root + 1e-3] {
                let r = newton(-1.0, 1.0, x0, g).expect("converges");
                let tol = root_tol(r);
                assert!(g(r).0 >= 0.0, "{root} from {x0}: f({r}) = {} < 0", g(r).0);
                assert!((r - root).abs() <= 2.0 * tol, "{root} from {x0}: {r}");
            }
        }
        // no root in the interval: none
        assert!(newton(0.0, 1.0, 0.5, |x| (x + 2.0, 1.0)).is_none());
    }

    #[test]
    fn the_hermite_start_is_the_root_of_the_cubic_through_the_ends() {
        // p(s) = (s - 0.3)(1 + s + s^2): values and slopes at the ends, root 0.3
        let p = |s: f64| (s - 0.3) * (1.0 + s + s * s);
        let dp = |s: f64| (1.0 + s + s * s) + (s - 0.3) * (1.0 + 2.0 * s);
        let r = hermite_root(p(0.0), p(1.0), dp(0.0), dp(1.0), 0.5).expect("a root");
        assert!((r - 0.3).abs() <= 1e-15, "{r}");
        // a straight line: exact from any start
        let r = hermite_root(-0.25, 0.75, 1.0, 1.0, 0.9).expect("a root");
        assert!((r - 0.25).abs() <= 1e-16, "{r}");
        // no root inside, or a falling function: none
        assert!(hermite_root(0.5, 1.5, 1.0, 1.0, 0.5).is_none());
        assert!(hermite_root(0.5, -0.5, -1.0, -1.0, 0.5).is_none());
    }
}
