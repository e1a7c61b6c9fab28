//! Event-aware time integration.
//!
//! Three kinds of method behind one driver:
//! - [`Method::GAlpha`]: first-order generalized-alpha (Jansen, Whiting & Hulbert 2000), the
//!   first-order form of the Newmark family the thesis uses; A-stable, second order, with
//!   high-frequency dissipation set by `rho_inf` (1 = none: the implicit midpoint rule). Every
//!   state (mechanical, electrical, controller) is integrated implicitly together; the Newton
//!   matrix is factorised once per (element-state pattern, step size) and reused.
//! - [`Method::Dopri5`], [`Method::Tsit5`]: explicit Runge-Kutta 5(4) pairs with error control
//!   and their 4th-order dense output.
//! - [`Method::Exponential`]: exponential time differencing (ETD2RK) on the linearisation of each
//!   element-state combination, the linear part propagated exactly in its modal basis; steps
//!   bounded by the events and the remainder's smoothness, not by the modes' frequencies.
//!
//! Every discontinuity (mesh-stiffness switch, fault-window edge, backlash contact change, speed
//! profile breakpoint) is located inside the step: profile breakpoints end a step, and a step
//! that passes a mode boundary is cut at the root of the event function on its dense output,
//! the state there read off the same interpolant. Within a step every element state is held
//! constant, so each method keeps its order across events.
//!
//! One concept per file:
//! - [`options`]: [`Method`] and [`SimOptions`] (what to run, validated once);
//! - [`steady`]: the steady operating point [`initial_state`] a run starts from;
//! - [`tableau`]: the Runge-Kutta tableaux and their dense outputs (DOPRI5, Tsit5);
//! - [`rk`]: the adaptive explicit stepper on any tableau; [`galpha`]: the implicit one;
//!   [`expo`]: the exponential one, with its cache of modal bases;
//! - [`root`]: locating the earliest event root on a step's dense output;
//! - [`output`]: the channel table, the recorder and the result ([`SimOutput`]);
//! - [`driver`]: the step loop's parts and [`simulate`];
//! - [`session`]: [`Session`], the step loop as a run that can be resumed (and its [`Input`]s),
//!   which [`simulate`] advances once over the whole run.
//!
//! Conventions: time in s, the state `y = [q, u, machine states]` in deviation coordinates
//! (see [`crate::dynamics`]); a stepper's dense output is parametrised by the step fraction
//! `theta` in [0, 1]; the steppers talk to the driver through the [`Stepper`] trait only.

mod cexp;
pub mod driver;
mod expo;
mod galpha;
pub mod options;
pub mod output;
mod rk;
mod root;
pub mod session;
pub mod steady;
mod tableau;

pub use driver::simulate;
pub use options::{Method, SimOptions};
pub use output::{available_channels, channel_info, Channel, SimOutput, Stats};
pub use session::{Input, Session};
pub use steady::initial_state;

use crate::dynamics::Dynamics;
use crate::error::EmptError;

/// A one-step method as the driver sees it: trial steps, their dense output, restarts.
trait Stepper {
    fn proposed(&self) -> f64;
    /// attempt a step of size h; Ok(true) accepted (by the error test), Ok(false) rejected
    fn try_step(&mut self, dy: &mut Dynamics, t: f64, y: &[f64], h: f64, limited: bool) -> Result<bool, EmptError>;
    fn y_new(&self) -> &[f64];
    fn interpolate(&self, y: &[f64], theta: f64, out: &mut [f64]);
    /// [`Self::interpolate`] of the entries `idx` only (the others of `out` are left as they are).
    fn interpolate_some(&self, y: &[f64], theta: f64, idx: &[usize], out: &mut [f64]);
    /// The state at the output times of `grid`, each handed to `sink(t_k, ys)` (`ys` has the
    /// state's length; only the entries `grid.idx` are written, or all for `None`). As
    /// [`Self::interpolate_some`] one sample at a time; a method may share the work of a step's
    /// samples.
    fn sample_grid(&self, grid: &Grid<'_>, ys: &mut [f64], sink: &mut dyn FnMut(f64, &[f64])) {
        sample_each(self, grid, ys, sink);
    }
    /// The samples of `grid` as rows appended to `rows`, each the states `grid.direct` then the
    /// combinations `grid.lin` (`ys` scratch of [`Self::sample_grid`]'s length): true where the
    /// method has this path, else false with nothing written. The values are those
    /// [`Self::sample_grid`] hands over.
    fn sample_rows(&self, grid: &Grid<'_>, ys: &mut [f64], rows: &mut Vec<f64>) -> bool {
        let _ = (grid, ys, rows);
        false
    }
    /// Dense-output coefficients, over the last trial step, of the combination `sum_j w_j y_j`
    /// (for [`Self::eval_projected`]: an event function's root costs a few flops per probe).
    fn project(&self, y: &[f64], w: &[(usize, f64)]) -> Projection;
    /// The combination projected by [`Self::project`] at `theta`; equal to combining
    /// [`Self::interpolate`] up to rounding.
    fn eval_projected(&self, p: &Projection, theta: f64) -> f64;
    fn accept(&mut self);
    fn reset(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]);
    fn stats(&self, s: &mut Stats);
    /// The state whose scaled error was largest in the last trial step (None where the method
    /// does not estimate one): named when the step collapses or the budget runs out.
    fn limiting_state(&self) -> Option<usize> {
        None
    }
    /// Whether the driver should end a step just past the next predicted switch (a method
    /// whose steps would otherwise pass many).
    fn ends_past_next_switch(&self) -> bool {
        false
    }
}

/// The output samples of one accepted step: times `k / fs` for `k` in `ks`, all inside the step
/// from `(t, y)` of size `h`, of the state entries `idx` (`None`: every one), and of the
/// combinations `lin` (`sum_j w_j y_j`, into the entries after the state's: `ys[y.len() + l]`).
///
/// With `idx` given, it holds every entry the combinations read too, and `direct` the entries
/// read for themselves: a method that evaluates a combination directly (one dot product over
/// the modes for a force, where its element's DOFs are six states) need produce only those.
struct Grid<'a> {
    y: &'a [f64],
    t: f64,
    h: f64,
    ks: std::ops::Range<usize>,
    fs: f64,
    idx: Option<&'a [usize]>,
    direct: &'a [usize],
    lin: &'a [Vec<(usize, f64)>],
}

impl Grid<'_> {
    /// `(t_k, theta_k)`: each sample's time and its place in the step, `(t_k - t) / h` in [0, 1].
    fn times(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.ks.clone().map(|k| {
            let tk = k as f64 / self.fs;
            (tk, ((tk - self.t) / self.h).clamp(0.0, 1.0))
        })
    }
}

/// `sum_j w_j x[j + offset]`: a recorded combination ([`Grid::lin`]), an event function's
/// linear form or its rate (`offset` the free DOFs, for the speeds).
#[inline]
fn combination(weights: &[(usize, f64)], x: &[f64], offset: usize) -> f64 {
    weights.iter().map(|&(j, c)| c * x[offset + j]).sum()
}

/// [`Stepper::sample_grid`] one sample at a time, by [`Stepper::interpolate_some`] (or
/// [`Stepper::interpolate`] for every entry).
fn sample_each<S: Stepper + ?Sized>(stepper: &S, grid: &Grid<'_>, ys: &mut [f64], sink: &mut dyn FnMut(f64, &[f64])) {
    let n = grid.y.len();
    for (tk, theta) in grid.times() {
        match grid.idx {
            Some(idx) => stepper.interpolate_some(grid.y, theta, idx, ys),
            None => stepper.interpolate(grid.y, theta, &mut ys[..n]),
        }
        for (l, w) in grid.lin.iter().enumerate() {
            ys[n + l] = combination(w, ys, 0);
        }
        sink(tk, ys);
    }
}

/// A linear combination of the states on a step's dense output, as [`Stepper::project`] gives it.
enum Projection {
    /// coefficients of a polynomial dense output in `theta`
    Poly([f64; 5]),
    /// the combination's row in a modal basis (the exponential stepper, which keeps it per
    /// basis) and the constant `sum_j w_j y_j - row . w0`
    Modal(std::rc::Rc<Vec<f64>>, f64),
}

/// `sum_i f(x_i)` in four interleaved partial sums: it vectorises, where one running sum keeps
/// the loop scalar, and the order is fixed, so the result is reproducible.
#[inline(always)]
fn lane_sum(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut chunks = x.chunks_exact(4);
    for c in &mut chunks {
        for j in 0..4 {
            acc[j] += f(c[j]);
        }
    }
    let tail: f64 = chunks.remainder().iter().map(|&v| f(v)).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// The index of the largest scaled error (NaN entries skipped): the state that limited a step.
fn largest_error(scaled: &[f64]) -> Option<usize> {
    scaled
        .iter()
        .enumerate()
        .filter(|(_, v)| !v.is_nan())
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .map(|(i, _)| i)
}

/// Whether every entry is finite, without a branch per entry: `x * 0` is 0 for a finite `x`
/// and NaN otherwise.
fn all_finite(x: &[f64]) -> bool {
    lane_sum(x, |v| v * 0.0) == 0.0
}
