//! The step loop's parts, and [`simulate`]: a [`Session`] advanced over the whole run, its
//! accepted steps sampled on the output grid. Each step is proposed (ending on any profile breakpoint), tried
//! until the error test accepts it, cut at the earliest event root it passed, sampled on the
//! output grid, checked for divergence, and followed by a restart where the modes changed.

use super::expo::Expo;
use super::galpha::GAlpha;
use super::output::Recorder;
use super::rk::Rk;
use super::session::Session;
use super::tableau::{Dp5, Ts5};
use super::{all_finite, initial_state, root, Method, SimOptions, SimOutput, Stats, Stepper};
use crate::dynamics::{Crossing, Dynamics};
use crate::error::{EmptError, IntegrationError};
use crate::system::{MachineDrive, System};
use std::f64::consts::PI;
use std::time::{Duration, Instant};

/// Smallest step (s) before a run gives up.
const H_MIN: f64 = 1e-14;

/// Largest step of the exponential method (s) unless `dt` caps it.
const EXPO_HMAX: f64 = 0.01;

/// Wall time between two calls of the progress callback (which is where a run is cancelled).
const CHECK_INTERVAL: Duration = Duration::from_millis(50);

/// The step counter of a run against its budget, and the clock of the cancellation checks.
pub(super) struct Budget {
    pub(super) tries: u64,
    pub(super) max: u64,
    /// the trial count at which the clock is read next
    pub(super) next_clock: u64,
    pub(super) last_check: Instant,
}

impl Budget {
    /// Count one trial step; the typed error when the budget is spent.
    fn spend(&mut self, stepper: &dyn Stepper, dy: &Dynamics, t: f64, h: f64) -> Result<(), EmptError> {
        self.tries += 1;
        if self.tries > self.max {
            return Err(IntegrationError::StepBudget {
                t,
                h,
                steps: self.tries - 1,
                max_steps: self.max,
                state: limiting(stepper, dy),
            }
            .into());
        }
        Ok(())
    }

    /// Whether the wall time since the last check has passed [`CHECK_INTERVAL`] (the clock is
    /// read every 16 trial steps).
    pub(super) fn check_due(&mut self) -> bool {
        if self.tries < self.next_clock {
            return false;
        }
        self.next_clock = self.tries + 16;
        let now = Instant::now();
        if now.duration_since(self.last_check) >= CHECK_INTERVAL {
            self.last_check = now;
            true
        } else {
            false
        }
    }
}

/// The name of the state that limited the last trial step, or "unknown".
fn limiting(stepper: &dyn Stepper, dy: &Dynamics) -> String {
    stepper.limiting_state().map_or_else(|| "unknown".into(), |i| dy.state_name(i))
}

/// Per-state error scales (mechanical angles, speeds, fluxes, controller states).
fn state_scales(sys: &System) -> (Vec<f64>, Vec<f64>) {
    let nf = sys.n_free;
    let mut abs = vec![1e-5; sys.n_states];
    let mut rel = vec![0.0; sys.n_states];
    for i in nf..2 * nf {
        abs[i] = 1e-5 * 2.0 * PI * 1000.0;
    }
    for m in &sys.machines {
        let s = m.state;
        for k in 0..m.n_states() {
            rel[s + k] = 1.0;
            abs[s + k] = match k {
                0 | 1 => m.params.flux,
                2 => 1.0,
                _ => 10.0,
            };
        }
    }
    (abs, rel)
}

/// The stepper of `opts.method`, with its first step size.
pub(super) fn new_stepper(sys: &System, opts: &SimOptions, n: usize) -> Box<dyn Stepper> {
    let (abs, rel) = state_scales(sys);
    match opts.method {
        Method::Dopri5 | Method::Tsit5 => {
            let hmax = opts.dt.unwrap_or(f64::INFINITY);
            let h0 = (1.0 / opts.fs).min(hmax).min(1e-5);
            if opts.method == Method::Dopri5 {
                Box::new(Rk::<Dp5>::new(n, h0, hmax, opts.rtol, abs, rel))
            } else {
                Box::new(Rk::<Ts5>::new(n, h0, hmax, opts.rtol, abs, rel))
            }
        }
        Method::Exponential => {
            let hmax = opts.dt.unwrap_or(EXPO_HMAX);
            let h0 = (1.0 / opts.fs).min(hmax).min(1e-5);
            let backlash = sys.elements.iter().any(|e| e.half_backlash > 0.0);
            Box::new(Expo::new(n, h0, hmax, 1.0 / opts.fs, opts.rtol, abs, rel, backlash))
        }
        Method::GAlpha { rho_inf } => {
            let h = opts.dt.unwrap_or((1.0 / opts.fs).min(2e-5));
            Box::new(GAlpha::new(n, rho_inf, h, opts.rtol, &abs))
        }
    }
}

/// The steady operating point plus the requested initial deviations.
pub(super) fn start_state(sys: &System, opts: &SimOptions) -> Result<Vec<f64>, EmptError> {
    let mut y = initial_state(sys)?;
    for (i, (port, dq, du)) in opts.initial_deviation.iter().enumerate() {
        let d = sys.port(port, &format!("initial[{i}]"))?;
        if d >= sys.n_free || !dq.is_finite() || !du.is_finite() {
            return Err(IntegrationError::InvalidOption {
                field: format!("initial[{port}]"),
                value: format!("({dq}, {du})"),
                allowed: "finite offsets on a free (not speed-driven) DOF".into(),
            }
            .into());
        }
        y[d] += dq;
        y[sys.n_free + d] += du;
    }
    Ok(y)
}

/// Every speed-profile breakpoint (the nominal one's and the machines' own), and the first
/// recorded sample `t = 0` after a pre-roll, sorted.
pub(super) fn breakpoints(sys: &System, settle: f64) -> Vec<f64> {
    let mut b: Vec<f64> = sys.profile.breakpoints().to_vec();
    if settle > 0.0 {
        // a step ends on the first recorded sample
        b.push(0.0);
    }
    for m in &sys.machines {
        if let MachineDrive::VectorControl { profile, .. } | MachineDrive::Engine { profile, .. } = &m.drive {
            b.extend_from_slice(profile.breakpoints());
        }
    }
    b.sort_by(|a, b| a.total_cmp(b));
    b
}

/// Try steps from `(t, y)` until one passes the error test, shrinking `h` as the stepper
/// proposes (`limited` set once it did).
pub(super) fn accepted_step(
    stepper: &mut dyn Stepper,
    dy: &mut Dynamics,
    t: f64,
    y: &[f64],
    h: &mut f64,
    limited: &mut bool,
    budget: &mut Budget,
) -> Result<(), EmptError> {
    loop {
        if *h < H_MIN || !h.is_finite() {
            return Err(IntegrationError::StepSizeTooSmall { t, h: *h, state: limiting(stepper, dy) }.into());
        }
        budget.spend(stepper, dy, t, *h)?;
        if stepper.try_step(dy, t, y, *h, *limited)? {
            return Ok(());
        }
        *h = stepper.proposed().min(*h);
        *limited = true;
    }
}

/// Where the accepted trial step of size `h` from `(t, y)` ends: `(crossing, end time, cut)`.
///
/// A step that passed a mode boundary is cut at the earliest root, found on its dense
/// output, and the state there (into `y_cut`) is read off the same interpolant. The modes are
/// held through the step, so the right-hand side it integrated is smooth and the interpolant
/// is exact to its order up to the root. (Cutting the step at a predicted event instead
/// needed a second, tiny step to cross it: two steps per mesh switch.)
#[allow(clippy::too_many_arguments)]
pub(super) fn step_end(
    stepper: &dyn Stepper,
    dy: &mut Dynamics,
    t: f64,
    y: &[f64],
    h: f64,
    scratch: &mut root::RootScratch,
    y_cut: &mut [f64],
    stats: &mut Stats,
) -> (Crossing, f64, bool) {
    let crossing = dy.check_step(t, y, t + h, stepper.y_new());
    if crossing != Crossing::Passed {
        return (crossing, t + h, false);
    }
    stats.located += 1;
    let t_root = root::earliest_root(stepper, dy, t, y, h, scratch);
    if t_root >= t + h {
        return (Crossing::Landed, t + h, false);
    }
    let t_cut = t_root.max(t + H_MIN);
    stepper.interpolate(y, (t_cut - t) / h, y_cut);
    (Crossing::Landed, t_cut, true)
}

/// Divergence after a step: a non-finite state, or a speed deviation above `speed_limit`
/// (100x the nominal speed of each DOF).
pub(super) fn check_divergence(
    sys: &System,
    dy: &Dynamics,
    t: f64,
    y: &[f64],
    speed_limit: &[f64],
) -> Result<(), EmptError> {
    if !all_finite(y) {
        let i = y.iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(IntegrationError::Diverged { t, dof: dy.state_name(i), cause: "non-finite state".into() }.into());
    }
    let speeds = &y[sys.n_free..2 * sys.n_free];
    if speeds.iter().zip(speed_limit).fold(false, |over, (u, lim)| over | (u.abs() > *lim)) {
        let i = speeds.iter().zip(speed_limit).position(|(u, lim)| u.abs() > *lim).unwrap_or(0);
        return Err(IntegrationError::Diverged {
            t,
            dof: sys.dofs[i].name.clone(),
            cause: format!("speed deviation {:.3e} rad/s exceeds 100x the nominal speed", speeds[i]),
        }
        .into());
    }
    Ok(())
}

/// Run a simulation from the steady operating point (after `opts.settle` seconds of pre-roll).
///
/// `progress(fraction)` is called every 1% of simulated time and at least every 50 ms of wall
/// time; returning `false` cancels.
///
/// # Errors
/// Invalid options, unknown channels, an output that would not fit in memory, a diverging run
/// (with the time and the state), a step size collapse or a spent step budget (with the state
/// that limited the step), a Newton failure, a cancellation.
pub fn simulate(
    sys: &System,
    opts: &SimOptions,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<SimOutput, EmptError> {
    let n_out = opts.output_samples()?;
    let mut rec = Recorder::new(sys, opts.channels.as_deref(), n_out)?;
    let mut session = Session::new(sys.clone(), opts)?;
    // output times t_k = k / fs; the number recorded so far is t_out.len()
    let mut t_out = Vec::with_capacity(n_out);
    if opts.settle == 0.0 {
        // record the t = 0 sample
        let mut dy = Dynamics::new(sys);
        dy.set_modes(0.0, session.state());
        rec.record(&mut dy, 0.0, session.state());
        t_out.push(0.0);
    }
    let fs = opts.fs;
    // the recorded channels read these states only: the others are not interpolated at the
    // output samples (the entries of `ys` outside them are never read)
    let read = rec.states_read();
    let direct = rec.direct_states().unwrap_or_default();
    // the combinations the channels read (a plain element's force), after the state in `ys`
    // (their weights set per step, with the step's modes)
    let mut lin = vec![];
    let mut ys = session.state().to_vec();
    ys.resize(ys.len() + rec.lin_count(), 0.0);
    // the layout of the rows of Recorder::record_rows, and a batch of them (at most BATCH
    // samples: a few kB, whatever the step's length)
    const BATCH: usize = 256;
    let entries = rec.row_entries();
    // whether those rows are laid out as the steppers' rows (Stepper::sample_rows)
    let rows_native = entries.as_ref().is_some_and(|e| {
        e.iter().copied().eq(direct.iter().copied().chain(sys.n_states..sys.n_states + rec.lin_count()))
    });
    let mut rows = Vec::with_capacity(BATCH * entries.as_ref().map_or(0, Vec::len));
    // outputs inside (t, t_new] of each accepted step, with the modes of that step
    let mut observe = |dy: &mut Dynamics, stepper: &dyn Stepper, t: f64, y: &[f64], h: f64, t_new: f64| {
        let k0 = t_out.len();
        let mut k1 = k0;
        while k1 < n_out && (k1 as f64 / fs) <= t_new * (1.0 + 1e-14) + 1e-300 {
            k1 += 1;
        }
        if k1 > k0 {
            rec.lin_weights(dy, &mut lin);
            let grid = super::Grid { y, t, h, ks: k0..k1, fs, idx: read.as_deref(), direct: &direct, lin: &lin };
            match &entries {
                // every channel a direct read: the samples' entries the channels read as rows,
                // recorded a batch at a time, channel by channel; the stepper writes the rows
                // where it can (their layout its own: the direct states, then the
                // combinations), else they are gathered from the samples
                Some(e) => {
                    for k in (k0..k1).step_by(BATCH) {
                        let ks = k..(k + BATCH).min(k1);
                        let sub = super::Grid { ks: ks.clone(), ..grid };
                        rows.clear();
                        if !(rows_native && stepper.sample_rows(&sub, &mut ys, &mut rows)) {
                            stepper.sample_grid(&sub, &mut ys, &mut |_, ys| rows.extend(e.iter().map(|&i| ys[i])));
                        }
                        rec.record_rows(dy, ks.map(|k| k as f64 / fs), &rows, e);
                    }
                }
                None => stepper.sample_grid(&grid, &mut ys, &mut |tk, ys| rec.record(dy, tk, ys)),
            }
            t_out.extend((k0..k1).map(|k| k as f64 / fs));
        }
    };
    session.advance_observed(opts.duration, &mut observe, progress)?;
    // pad any last sample lost to rounding at the very end
    if t_out.len() < n_out {
        let mut dy = Dynamics::new(sys);
        dy.set_modes(session.time(), session.state());
        while t_out.len() < n_out {
            let tk = t_out.len() as f64 / opts.fs;
            rec.record(&mut dy, tk, session.state());
            t_out.push(tk);
        }
    }
    let stats = session.stats();
    progress(1.0);
    Ok(SimOutput { t: t_out, fs: opts.fs, channels: rec.out, stats, method: opts.method.name() })
}
