//! [`Session`]: a run that can be resumed. It owns the model, the state and the stepper; each
//! [`Session::advance_to`] runs the step loop of [`super::driver`] up to a time and ends a step
//! exactly there, so a caller that advances in pieces (an FMU's `doStep`, a co-simulation
//! master) gets the same solution, to the integrator's tolerance, as one [`super::simulate`].
//!
//! Inputs ([`Input`]: a motor's speed command, a torque source's torque, a generator's load
//! resistance, the speed of the speed source that defines the nominal rotation) are piecewise
//! constant: [`Session::set_input`] changes one from the present time
//! on and the stepper restarts there, as at a profile breakpoint.

use super::driver::{self, Budget};
use super::output::Recorder;
use super::{SimOptions, Stats, Stepper};
use crate::dynamics::{Crossing, Dynamics, Modes};
use crate::error::{EmptError, IntegrationError};
use crate::profile::SpeedProfile;
use crate::system::{MachineDrive, System};
use std::time::Instant;

/// What an input acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    /// speed command (rad/s) of a speed-controlled machine or an engine: `machines[i]`
    SpeedCommand(usize),
    /// the torque (N.m) of a machine driven as a torque source: `machines[i]`
    MachineTorque(usize),
    /// the load resistance (Ohm) of a machine on a resistive bank: `machines[i]`
    LoadResistance(usize),
    /// the mean torque (N.m) of an external torque source: `torques[i]`
    ExternalTorque(usize),
    /// the speed (rad/s) of the speed source that defines the nominal rotation (the model's
    /// reference DOF, kinematically driven)
    SourceSpeed,
}

/// An input of a model: a drive command or a load, held constant between changes.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Input {
    /// `generator.load_resistance`, `motor.speed_command`, ...
    pub name: String,
    /// SI unit: "rad/s", "N.m" or "Ohm"
    pub unit: &'static str,
    /// what it means, for a model description
    pub description: String,
    /// the model's own value at t = 0
    pub start: f64,
    /// allowed range (inclusive)
    pub min: f64,
    pub max: f64,
    #[serde(skip)]
    target: Target,
}

impl Input {
    /// Every input a model has, in the order of its machines, then its torque sources.
    #[must_use]
    pub fn all(sys: &System) -> Vec<Input> {
        let mut v = vec![];
        for (i, m) in sys.machines.iter().enumerate() {
            let n = &m.name;
            match &m.drive {
                MachineDrive::VectorControl { profile, .. } | MachineDrive::Engine { profile, .. } => v.push(Input {
                    name: format!("{n}.speed_command"),
                    unit: "rad/s",
                    description: format!("speed command of {n} (replaces its speed profile)"),
                    start: profile.speed(0.0),
                    min: -1e6 * std::f64::consts::PI / 30.0,
                    max: 1e6 * std::f64::consts::PI / 30.0,
                    target: Target::SpeedCommand(i),
                }),
                MachineDrive::TorqueSource { torque } => v.push(Input {
                    name: format!("{n}.torque_command"),
                    unit: "N.m",
                    description: format!("air-gap torque of {n}"),
                    start: *torque,
                    min: -1e9,
                    max: 1e9,
                    target: Target::MachineTorque(i),
                }),
                MachineDrive::Resistive { resistance } => v.push(Input {
                    name: format!("{n}.load_resistance"),
                    unit: "Ohm",
                    description: format!("load resistance per phase of {n}"),
                    start: *resistance,
                    min: 1e-6,
                    max: 1e9,
                    target: Target::LoadResistance(i),
                }),
            }
        }
        if sys.dofs.get(sys.reference).is_some_and(|d| d.prescribed.is_some()) {
            let n = &sys.dofs[sys.reference].name;
            v.push(Input {
                name: format!("{n}.speed_command"),
                unit: "rad/s",
                description: format!(
                    "speed of the speed source {n} (the nominal rotation; its fluctuation rides on it)"
                ),
                start: sys.profile.speed(0.0),
                min: -1e6 * std::f64::consts::PI / 30.0,
                max: 1e6 * std::f64::consts::PI / 30.0,
                target: Target::SourceSpeed,
            });
        }
        for (i, t) in sys.torques.iter().enumerate() {
            v.push(Input {
                name: format!("{}.torque", t.name),
                unit: "N.m",
                description: format!("mean torque of {}", t.name),
                start: t.mean,
                min: -1e9,
                max: 1e9,
                target: Target::ExternalTorque(i),
            });
        }
        v
    }

    /// The input called `name`.
    ///
    /// # Errors
    /// [`IntegrationError::InvalidOption`] (field `inputs`) listing the model's inputs.
    pub fn find(sys: &System, name: &str) -> Result<Input, IntegrationError> {
        let all = Input::all(sys);
        all.iter().find(|i| i.name == name).cloned().ok_or_else(|| IntegrationError::InvalidOption {
            field: "inputs".into(),
            value: name.into(),
            allowed: if all.is_empty() {
                "none: this model has no drive command or load to set".into()
            } else {
                all.iter().map(|i| i.name.as_str()).collect::<Vec<_>>().join(", ")
            },
        })
    }

    /// Set this input of `sys` to `value` (a speed command replaces the machine's profile by
    /// the constant `value`).
    ///
    /// # Errors
    /// [`IntegrationError::InvalidOption`] naming the input when `value` is outside
    /// [`Input::min`, `Input::max`] or not finite.
    pub fn apply(&self, sys: &mut System, value: f64) -> Result<(), IntegrationError> {
        self.check(value)?;
        match self.target {
            Target::SpeedCommand(i) => match &mut sys.machines[i].drive {
                MachineDrive::VectorControl { profile, .. } | MachineDrive::Engine { profile, .. } => {
                    *profile = SpeedProfile::constant(value);
                }
                _ => {}
            },
            Target::MachineTorque(i) => {
                if let MachineDrive::TorqueSource { torque } = &mut sys.machines[i].drive {
                    *torque = value;
                }
            }
            Target::LoadResistance(i) => {
                if let MachineDrive::Resistive { resistance } = &mut sys.machines[i].drive {
                    *resistance = value;
                }
            }
            Target::ExternalTorque(i) => sys.torques[i].mean = value,
            // before a run (during one, `Session::set_input` also carries the state over)
            Target::SourceSpeed => sys.profile = SpeedProfile::constant(value),
        }
        Ok(())
    }

    /// `value` against the input's range.
    ///
    /// # Errors
    /// [`IntegrationError::InvalidOption`] naming the input.
    pub fn check(&self, value: f64) -> Result<(), IntegrationError> {
        if !(value.is_finite() && value >= self.min && value <= self.max) {
            return Err(IntegrationError::InvalidOption {
                field: self.name.clone(),
                value: value.to_string(),
                allowed: format!("finite, in [{:e}, {:e}] {}", self.min, self.max, self.unit),
            });
        }
        Ok(())
    }

    /// [`Input::apply`] before a run starts: a speed command of the machine that defines the
    /// nominal rotation (the reference, whose profile it shares) moves the nominal rotation
    /// too, so that the run starts on the operating point of the commanded speed, as a model
    /// written with that speed does.
    ///
    /// # Errors
    /// As [`Input::apply`].
    pub fn apply_at_start(&self, sys: &mut System, value: f64) -> Result<(), IntegrationError> {
        if let Target::SpeedCommand(i) = self.target {
            let m = &sys.machines[i];
            let shares = match &m.drive {
                MachineDrive::VectorControl { profile, .. } | MachineDrive::Engine { profile, .. } => {
                    m.dof == sys.reference && *profile == sys.profile
                }
                _ => false,
            };
            self.apply(sys, value)?;
            if shares {
                sys.profile = SpeedProfile::constant(value);
            }
            return Ok(());
        }
        self.apply(sys, value)
    }

    /// The present value of this input in `sys` (a speed command: the profile's at `t`).
    #[must_use]
    pub fn value(&self, sys: &System, t: f64) -> f64 {
        match self.target {
            Target::SpeedCommand(i) => match &sys.machines[i].drive {
                MachineDrive::VectorControl { profile, .. } | MachineDrive::Engine { profile, .. } => profile.speed(t),
                _ => f64::NAN,
            },
            Target::MachineTorque(i) => match sys.machines[i].drive {
                MachineDrive::TorqueSource { torque } => torque,
                _ => f64::NAN,
            },
            Target::LoadResistance(i) => match sys.machines[i].drive {
                MachineDrive::Resistive { resistance } => resistance,
                _ => f64::NAN,
            },
            Target::ExternalTorque(i) => sys.torques[i].mean,
            Target::SourceSpeed => sys.profile.speed(t),
        }
    }
}

/// A resumable run: starts at `t = -opts.settle` from the steady operating point (as
/// [`super::simulate`]) and is advanced by [`Session::advance_to`].
pub struct Session {
    sys: System,
    stepper: Box<dyn Stepper>,
    y: Vec<f64>,
    t: f64,
    stats: Stats,
    breakpoints: Vec<f64>,
    budget: Budget,
    speed_limit: Vec<f64>,
    /// an input changed: the stepper restarts before the next step
    restart: bool,
    /// the element modes at the end of the last advance (each advance rebuilds its
    /// `Dynamics` from the state; modes that differ restart the stepper)
    modes: Option<Modes>,
    n_rhs: u64,
}

/// What the step loop reports after each accepted step: the stepper (for its dense output),
/// the step's start `(t, y)`, its size `h` and where it ended, `t_new`.
pub(super) type Observer<'o> = dyn FnMut(&mut Dynamics, &dyn Stepper, f64, &[f64], f64, f64) + 'o;

impl Session {
    /// Validate the options and place the run at `t = -opts.settle`, on the operating point
    /// plus `opts.initial_deviation`.
    ///
    /// # Errors
    /// Invalid options or initial deviations, a model without a steady operating point.
    pub fn new(sys: System, opts: &SimOptions) -> Result<Session, EmptError> {
        opts.output_samples()?;
        let y = driver::start_state(&sys, opts)?;
        let n = y.len();
        let stepper = driver::new_stepper(&sys, opts, n);
        let breakpoints = driver::breakpoints(&sys, opts.settle);
        let speed_limit: Vec<f64> =
            (0..sys.n_free).map(|i| 100.0 * (sys.kappa[i].abs() * sys.profile.initial_speed().abs() + 10.0)).collect();
        let budget = Budget { tries: 0, max: opts.step_budget(), next_clock: 16, last_check: Instant::now() };
        Ok(Session {
            sys,
            stepper,
            y,
            t: -opts.settle,
            stats: Stats::default(),
            breakpoints,
            budget,
            speed_limit,
            restart: true,
            modes: None,
            n_rhs: 0,
        })
    }

    /// The present time (s).
    #[must_use]
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The model as it is now (inputs applied).
    #[must_use]
    pub fn system(&self) -> &System {
        &self.sys
    }

    /// The present state `[q, u, machine states]` (deviation coordinates).
    #[must_use]
    pub fn state(&self) -> &[f64] {
        &self.y
    }

    /// Counters so far (`rhs` included).
    #[must_use]
    pub fn stats(&self) -> Stats {
        let mut s = self.stats.clone();
        s.rhs = self.n_rhs;
        self.stepper.stats(&mut s);
        s
    }

    /// Set an input from the present time on; the stepper restarts here. Setting the value it
    /// already has changes nothing.
    ///
    /// # Errors
    /// An unknown input name or a value out of its range ([`Input::find`], [`Input::apply`]).
    pub fn set_input(&mut self, name: &str, value: f64) -> Result<(), EmptError> {
        let input = Input::find(&self.sys, name)?;
        if input.value(&self.sys, self.t) == value {
            return Ok(());
        }
        if input.target == Target::SourceSpeed {
            // the nominal rotation changes speed here: its angle stays continuous, and so do
            // the free DOFs' absolute speeds (`kappa w + u`), so their deviations take the jump
            input.check(value)?;
            let (phi, w_old, _) = self.sys.profile.state(self.t);
            self.sys.profile = SpeedProfile::held(self.t, phi, value);
            let nf = self.sys.n_free;
            for i in 0..nf {
                self.y[nf + i] += self.sys.kappa[i] * (w_old - value);
            }
        } else {
            input.apply(&mut self.sys, value)?;
        }
        // a changed speed profile has its own breakpoints (a constant one: none)
        self.breakpoints = driver::breakpoints(&self.sys, 0.0);
        self.breakpoints.retain(|&b| b > self.t);
        self.restart = true;
        Ok(())
    }

    /// Channel values at the present time, the channels' columns concatenated in order
    /// (`i_abc` gives three).
    ///
    /// # Errors
    /// An unknown channel ([`IntegrationError::UnknownChannel`]).
    pub fn values(&self, channels: &[String]) -> Result<Vec<f64>, EmptError> {
        let mut rec = Recorder::new(&self.sys, Some(channels), 1)?;
        let mut dy = Dynamics::new(&self.sys);
        dy.set_modes(self.t, &self.y);
        rec.record(&mut dy, self.t, &self.y);
        Ok(rec.out.into_iter().flat_map(|c| c.data).collect())
    }

    /// Integrate to `t_end`, ending a step exactly there.
    ///
    /// # Errors
    /// As [`super::simulate`]: divergence, step size collapse, spent step budget, Newton failure.
    pub fn advance_to(&mut self, t_end: f64) -> Result<(), EmptError> {
        self.advance_observed(t_end, &mut |_, _, _, _, _, _| {}, &mut |_| true)
    }

    /// [`Self::advance_to`], reporting every accepted step to `observe` and the completed
    /// fraction of `[start, t_end]` to `progress` (every 1% and at least every 50 ms of wall
    /// time; `false` cancels).
    pub(super) fn advance_observed(
        &mut self,
        t_end: f64,
        observe: &mut Observer<'_>,
        progress: &mut dyn FnMut(f64) -> bool,
    ) -> Result<(), EmptError> {
        if !t_end.is_finite() || t_end < self.t {
            return Err(IntegrationError::InvalidOption {
                field: "t_end".into(),
                value: t_end.to_string(),
                allowed: format!("finite and >= the present time {}", self.t),
            }
            .into());
        }
        let Session { sys, stepper, y, t, stats, breakpoints, budget, speed_limit, restart, modes, n_rhs } = self;
        let n = y.len();
        let t0 = *t;
        let span = t_end - t0;
        let mut dy = Dynamics::new(sys);
        dy.set_modes(*t, y);
        if modes.as_ref() != Some(&dy.modes) {
            *restart = true;
        }
        if *restart {
            stepper.reset(&mut dy, *t, y);
            *restart = false;
        }
        let mut scratch = super::root::RootScratch::new(n);
        let mut y_cut = vec![0.0; n];
        let mut next_progress = 0.01;
        let result = (|| -> Result<(), EmptError> {
            loop {
                let remaining = t_end - *t;
                if remaining <= 1e-12 * t_end.abs().max(1.0) {
                    break;
                }
                let mut h = stepper.proposed().min(remaining);
                for &b in breakpoints.iter() {
                    if b > *t + 1e-15 && b < *t + h {
                        h = b - *t;
                    }
                }
                if stepper.ends_past_next_switch() {
                    // 5% past the predicted time (the prediction is at the present rate), so
                    // that the step passes the boundary and the root finder locates it
                    let ahead = dy.next_switch_time(*t, y) - *t;
                    if ahead.is_finite() {
                        h = h.min(ahead * 1.05 + 1e-9);
                    }
                }
                let mut limited = h < stepper.proposed();
                driver::accepted_step(stepper.as_mut(), &mut dy, *t, y, &mut h, &mut limited, budget)?;
                let (crossing, t_new, cut) =
                    driver::step_end(stepper.as_ref(), &mut dy, *t, y, h, &mut scratch, &mut y_cut, stats);
                observe(&mut dy, stepper.as_ref(), *t, y, h, t_new);
                if cut {
                    y.copy_from_slice(&y_cut);
                } else {
                    y.copy_from_slice(stepper.y_new());
                }
                stepper.accept();
                *t = t_new;
                stats.steps += 1;
                driver::check_divergence(sys, &dy, *t, y, speed_limit)?;
                let at_breakpoint = breakpoints.iter().any(|&b| (b - *t).abs() < 1e-13);
                // modes can change only where an event function reached a boundary (check_step
                // sees every switch that could, and every backlash gap)
                // (a cut step always restarts: its end is not the stepper's)
                if at_breakpoint {
                    dy.forget_predictions();
                }
                if (crossing != Crossing::None && dy.set_modes(*t, y)) || at_breakpoint || cut {
                    stats.events += 1;
                    stepper.reset(&mut dy, *t, y);
                }
                let done = (*t - t0) / span;
                let on_clock = budget.check_due();
                if done >= next_progress || on_clock {
                    if done >= next_progress {
                        next_progress = (done + 0.01).min(1.0 + 1e-9);
                    }
                    if !progress(done) {
                        return Err(IntegrationError::Cancelled { t: *t }.into());
                    }
                }
            }
            Ok(())
        })();
        *n_rhs += dy.n_rhs;
        *modes = Some(dy.modes.clone());
        result?;
        // a remainder below the loop's threshold: the state is that of the last step's end
        *t = t_end;
        Ok(())
    }
}
