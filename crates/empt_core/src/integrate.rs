//! Event-aware time integration.
//!
//! Two methods behind one driver:
//! - [`Method::GAlpha`]: first-order generalized-alpha (Jansen, Whiting & Hulbert 2000), the
//!   first-order form of the Newmark family the thesis uses; A-stable, second order, with
//!   high-frequency dissipation set by `rho_inf` (1 = none: the implicit midpoint rule). Every
//!   state (mechanical, electrical, controller) is integrated implicitly together; the Newton
//!   matrix is factorised once per (element-state pattern, step size) and reused.
//! - [`Method::Dopri5`]: explicit Dormand-Prince 5(4) with error control and its 4th-order dense
//!   output.
//!
//! Every discontinuity (mesh-stiffness switch, fault-window edge, backlash contact change, speed
//! profile breakpoint) is located inside the step: profile breakpoints end a step, and a step
//! that passes a mode boundary is cut at the root of the event function on its dense output,
//! the state there read off the same interpolant. Within a step every element state is held
//! constant, so each method keeps its order across events.

use crate::dynamics::{Crossing, Dynamics, EventFn, LinearEvent};
use crate::error::{EmptError, IntegrationError, ModelError};
use crate::model::{ElementKind, MachineDrive, System};
use crate::signal::dq_to_abc_sample;
use nalgebra::{DMatrix, DVector};
use std::collections::HashMap;
use std::f64::consts::PI;

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// implicit generalized-alpha, spectral radius at infinity `rho_inf` in [0, 1]
    GAlpha { rho_inf: f64 },
    /// explicit Dormand-Prince 5(4), adaptive
    Dopri5,
    /// explicit Tsitouras 5(4), adaptive (the same step control and events as `Dopri5`)
    Tsit5,
}

impl Method {
    /// Parse "galpha" (rho_inf 0.9), "galpha:0.5", "midpoint" (rho_inf 1), "dopri5", "tsit5".
    pub fn parse(s: &str) -> Result<Method, IntegrationError> {
        let bad = || IntegrationError::InvalidOption {
            field: "method".into(),
            value: s.into(),
            allowed: "\"dopri5\", \"tsit5\", \"galpha\", \"galpha:RHO\" (RHO in [0, 1]), \"midpoint\"".into(),
        };
        match s {
            "dopri5" | "rk45" | "dp5" => Ok(Method::Dopri5),
            "tsit5" => Ok(Method::Tsit5),
            "galpha" | "generalized-alpha" | "newmark" => Ok(Method::GAlpha { rho_inf: 0.9 }),
            "midpoint" | "trapezoidal" => Ok(Method::GAlpha { rho_inf: 1.0 }),
            _ => {
                if let Some(r) = s.strip_prefix("galpha:") {
                    let rho: f64 = r.parse().map_err(|_| bad())?;
                    if (0.0..=1.0).contains(&rho) {
                        return Ok(Method::GAlpha { rho_inf: rho });
                    }
                }
                Err(bad())
            }
        }
    }

    #[must_use]
    pub fn name(&self) -> String {
        match self {
            Method::Dopri5 => "dopri5".into(),
            Method::Tsit5 => "tsit5".into(),
            Method::GAlpha { rho_inf } => format!("galpha:{rho_inf}"),
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// simulated time (s)
    pub duration: f64,
    /// output sample rate (Hz)
    pub fs: f64,
    /// fixed step of a fixed-step method; cap of an adaptive one (s)
    pub dt: Option<f64>,
    pub method: Method,
    /// tolerance: error per step relative to the state scales (adaptive) and Newton tolerance
    pub rtol: f64,
    /// channel names; None = the default set
    pub channels: Option<Vec<String>>,
    /// (port, angle offset rad, speed offset rad/s) added to the steady operating point
    pub initial_deviation: Vec<(String, f64, f64)>,
    /// Pre-roll (s): the run starts at `t = -settle` from the operating point and records from
    /// `t = 0`, so the recorded samples are on the settled (periodic) response. See
    /// [`settle_time`] for the default the Python layer uses.
    pub settle: f64,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            duration: 1.0,
            fs: 50_000.0,
            dt: None,
            method: Method::Dopri5,
            rtol: 1e-4,
            channels: None,
            initial_deviation: vec![],
            settle: 0.0,
        }
    }
}

/// Counters of a run.
#[derive(Debug, Clone, Default)]
pub struct Stats {
    pub steps: u64,
    pub rejected: u64,
    pub events: u64,
    pub located: u64,
    pub rhs: u64,
    pub factorizations: u64,
    pub jacobians: u64,
}

/// One recorded channel: `width` columns, row-major.
#[derive(Debug, Clone)]
pub struct Channel {
    pub name: String,
    pub width: usize,
    pub data: Vec<f64>,
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct SimOutput {
    pub t: Vec<f64>,
    pub fs: f64,
    pub channels: Vec<Channel>,
    pub stats: Stats,
    pub method: String,
}

impl SimOutput {
    #[must_use]
    pub fn get(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }
}

#[derive(Debug, Clone, Copy)]
enum Ch {
    Theta(usize),
    Speed(usize),
    Accel(usize),
    Id(usize),
    Iq(usize),
    Iabc(usize),
    Vdq(usize),
    Vd(usize),
    Vq(usize),
    Torque(usize),
    Encoder(usize),
    Force(usize),
    Dte(usize),
    Stiffness(usize),
    Contact(usize),
    Twist(usize),
    CouplingTorque(usize),
}

fn channel_table(sys: &System) -> Vec<(String, Ch, bool)> {
    // (name, channel, in the default set)
    let mut v = vec![];
    for (port, &d) in &sys.ports {
        let primary = sys.dofs[d].name == *port;
        v.push((format!("{port}.theta"), Ch::Theta(d), primary));
        v.push((format!("{port}.speed"), Ch::Speed(d), primary));
        v.push((format!("{port}.accel"), Ch::Accel(d), false));
    }
    for (mi, m) in sys.machines.iter().enumerate() {
        let n = &m.name;
        v.push((format!("{n}.torque"), Ch::Torque(mi), true));
        if matches!(m.drive, MachineDrive::Engine { .. }) {
            v.push((format!("{n}.fuel"), Ch::Iq(mi), true));
            continue;
        }
        if !matches!(m.drive, MachineDrive::TorqueSource { .. }) {
            v.push((format!("{n}.i_d"), Ch::Id(mi), true));
            v.push((format!("{n}.i_q"), Ch::Iq(mi), true));
            v.push((format!("{n}.i_abc"), Ch::Iabc(mi), true));
            v.push((format!("{n}.v_dq"), Ch::Vdq(mi), true));
            v.push((format!("{n}.v_d"), Ch::Vd(mi), false));
            v.push((format!("{n}.v_q"), Ch::Vq(mi), false));
        }
        v.push((format!("{n}.encoder"), Ch::Encoder(mi), true));
    }
    for (e, el) in sys.elements.iter().enumerate() {
        let n = &el.name;
        match el.kind {
            ElementKind::Mesh => {
                v.push((format!("{n}.force"), Ch::Force(e), true));
                v.push((format!("{n}.dte"), Ch::Dte(e), true));
                v.push((format!("{n}.stiffness"), Ch::Stiffness(e), false));
                if el.half_backlash > 0.0 {
                    v.push((format!("{n}.contact"), Ch::Contact(e), true));
                }
            }
            ElementKind::Coupling => {
                v.push((format!("{n}.torque"), Ch::CouplingTorque(e), true));
                v.push((format!("{n}.twist"), Ch::Twist(e), false));
            }
        }
    }
    v
}

/// Every channel name a model can record, default set first.
#[must_use]
pub fn available_channels(sys: &System) -> Vec<String> {
    let t = channel_table(sys);
    let mut out: Vec<String> = t.iter().filter(|c| c.2).map(|c| c.0.clone()).collect();
    out.extend(t.iter().filter(|c| !c.2).map(|c| c.0.clone()));
    out
}

/// Steady operating point: rigid rotation at the initial nominal speed, static element
/// deflections under the steady load, machine fluxes and controller states in steady state.
///
/// # Errors
/// [`ModelError::SteadyState`] if the static problem has no solution.
pub fn initial_state(sys: &System) -> Result<Vec<f64>, ModelError> {
    let nf = sys.n_free;
    let mut y = vec![0.0; sys.n_states];
    let w0 = sys.profile.initial_speed();
    let mut torque = vec![0.0; sys.dofs.len()];
    // load torques; the (first) speed-controlled motor balances them
    let balance = sys.rigid_load_power_coefficient();
    let vc: Vec<usize> = sys
        .machines
        .iter()
        .enumerate()
        .filter(|(_, m)| matches!(m.drive, MachineDrive::VectorControl { .. } | MachineDrive::Engine { .. }))
        .map(|(i, _)| i)
        .collect();
    let reference_prescribed = sys.dofs[sys.reference].prescribed.is_some();
    if vc.len() > 1 {
        return Err(ModelError::SteadyState { message: "more than one speed-controlled machine".into() });
    }
    if vc.is_empty() && !reference_prescribed && balance.abs() > 1e-9 {
        return Err(ModelError::SteadyState {
            message: format!("external torques do not balance at the operating point (net power coefficient {balance:.4} N.m): add a speed-controlled motor, a speed source, or a balancing torque source (torque = null)"),
        });
    }
    for (mi, m) in sys.machines.iter().enumerate() {
        let w = w0 * sys.kappa[m.dof];
        let s = m.state;
        let p = &m.params;
        match m.drive {
            MachineDrive::Resistive { resistance } => {
                let (i_d, i_q) = p.resistive_steady_currents(resistance, w);
                y[s] = p.ld * i_d + p.flux;
                y[s + 1] = p.lq * i_q;
                torque[m.dof] += p.torque(i_d, i_q);
            }
            MachineDrive::TorqueSource { torque: t } => torque[m.dof] += t,
            MachineDrive::Engine { gain, friction, .. } => {
                // the engine balances the load; its friction adds to what it must produce
                let t_m = -balance / sys.kappa[m.dof];
                let t_eng = t_m + friction * w;
                y[s] = t_eng;
                y[s + 1] = t_eng;
                y[s + 2] = t_eng / gain;
                torque[m.dof] += t_m;
            }
            MachineDrive::VectorControl { .. } => {
                let _ = mi;
                let t_m = -balance / sys.kappa[m.dof];
                let i_q = t_m / (1.5 * p.pole_pairs * p.flux);
                if let MachineDrive::VectorControl { v_max, .. } = m.drive {
                    // steady voltage with i_d = 0: v_d = -w_r L_q i_q, v_q = r_s i_q + w_r lambda_f
                    let wr = p.pole_pairs * w;
                    let v = (wr * p.lq * i_q).hypot(p.rs * i_q + wr * p.flux);
                    if v > v_max * (1.0 + 1e-9) {
                        return Err(ModelError::SteadyState {
                            message: format!(
                                "{}: the operating point needs {v:.1} V peak phase voltage with i_d = 0, above drive.v_max = {v_max} V; raise `{}.drive.v_max`",
                                m.name, m.name
                            ),
                        });
                    }
                }
                y[s] = p.flux;
                y[s + 1] = p.lq * i_q;
                y[s + 2] = i_q;
                y[s + 3] = 0.0;
                y[s + 4] = p.rs * i_q;
                torque[m.dof] += t_m;
            }
        }
    }
    for d in &sys.drags {
        torque[d.dof] -= d.model.torque(w0 * sys.kappa[d.dof]);
    }
    for t in &sys.torques {
        torque[t.dof] += t.mean;
    }
    // static deflections: K(t=0 states) q = T (+ transmission-error and backlash offsets);
    // minimum-norm solution (orthogonal to the rigid mode); contact sides found by iteration
    let mut dynm = Dynamics::new(sys);
    dynm.set_modes(0.0, &y);
    let mut contact: Vec<i8> = sys.elements.iter().map(|e| if e.half_backlash > 0.0 { 1 } else { 1 }).collect();
    let phi0 = sys.profile.angle(0.0);
    let mut q = DVector::zeros(nf);
    for _iter in 0..8 {
        let kel: Vec<f64> = (0..sys.elements.len())
            .map(|e| if sys.elements[e].half_backlash > 0.0 && contact[e] == 0 { 0.0 } else { dynm.stiffness()[e] })
            .collect();
        let k = sys.stiffness_with(&kel);
        let mut rhs = DVector::from_iterator(nf, torque.iter().take(nf).copied());
        for (e, el) in sys.elements.iter().enumerate() {
            let mut off: f64 = el.te.iter().map(|te| te.amplitude * (te.rate * phi0 + te.phase).sin()).sum();
            if el.half_backlash > 0.0 {
                off += contact[e] as f64 * el.half_backlash;
            }
            for &(j, c) in &el.row {
                if j < nf {
                    rhs[j] += kel[e] * off * c;
                }
            }
        }
        let svd = k.svd(true, true);
        let smax = svd.singular_values.max();
        q = svd
            .solve(&rhs, 1e-10 * smax.max(1e-300))
            .map_err(|e| ModelError::SteadyState { message: format!("static deflection: {e}") })?;
        // update backlash contact sides from the deflections
        let mut changed = false;
        for (e, el) in sys.elements.iter().enumerate() {
            if el.half_backlash <= 0.0 {
                continue;
            }
            let d: f64 = el.row.iter().filter(|(j, _)| *j < nf).map(|&(j, c)| c * q[j]).sum();
            let new = if d > el.half_backlash + 1e-15 {
                1
            } else if d < -el.half_backlash - 1e-15 {
                -1
            } else {
                0
            };
            if new != contact[e] {
                contact[e] = new;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    // keep the reference DOF at zero deviation (a rigid shift changes no deflection)
    if sys.reference < nf {
        let shift = q[sys.reference];
        for i in 0..nf {
            q[i] -= shift * sys.kappa[i];
        }
    }
    y[..nf].copy_from_slice(q.as_slice());
    // prescribed DOFs start with their prescribed speed fluctuation
    Ok(y)
}

/// Per-state error scales (mechanical angles, speeds, fluxes, controller states).
pub(crate) fn state_scales(sys: &System) -> (Vec<f64>, Vec<f64>) {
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

trait Stepper {
    fn proposed(&self) -> f64;
    /// attempt a step of size h; Ok(true) accepted (by the error test), Ok(false) rejected
    fn try_step(&mut self, dy: &mut Dynamics, t: f64, y: &[f64], h: f64, limited: bool) -> Result<bool, EmptError>;
    fn y_new(&self) -> &[f64];
    fn interpolate(&self, y: &[f64], theta: f64, out: &mut [f64]);
    /// [`Self::interpolate`] of the entries `idx` only (the others of `out` are left as they are).
    fn interpolate_some(&self, y: &[f64], theta: f64, idx: &[usize], out: &mut [f64]);
    /// Dense-output coefficients, over the last trial step, of the combination `sum_j w_j y_j`
    /// (for [`Self::eval_projected`]: an event function's root costs a few flops per probe).
    fn project(&self, y: &[f64], w: &[(usize, f64)]) -> [f64; 5];
    /// The combination projected by [`Self::project`] at `theta`; equal to combining
    /// [`Self::interpolate`] up to rounding.
    fn eval_projected(&self, p: &[f64; 5], theta: f64) -> f64;
    fn accept(&mut self);
    fn reset(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]);
    fn stats(&self, s: &mut Stats);
}

// ---------------------------------------------------------------- explicit Runge-Kutta 5(4)

/// A 7-stage FSAL explicit Runge-Kutta 5(4) pair with a 4th-order dense output: its tableau
/// and interpolant. [`Rk`] runs any of them through the same stage loops and step control.
trait Tableau {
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
fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `sum_j w_j k_j` as a chain of [`madd`] from `w_0 k_0` (without FMA: the plain left-to-right
/// sum).
#[inline(always)]
fn dot<const F: bool, const N: usize>(w: &[f64], k: [f64; N]) -> f64 {
    let mut s = w[0] * k[0];
    for j in 1..N {
        s = madd::<F>(w[j], k[j], s);
    }
    s
}

/// Dormand & Prince 5(4) (DOPRI5), with Hairer's dense output.
struct Dp5;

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
struct Ts5;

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

/// An adaptive explicit Runge-Kutta 5(4) stepper on tableau `T`.
struct Rk<T: Tableau> {
    k: [Vec<f64>; 7],
    /// dense-output coefficients of the last trial step ([`Tableau::cont`]), built by
    /// `try_step` so each interpolation costs four multiply-adds per state
    cont: [Vec<f64>; 4],
    tmp: Vec<f64>,
    ynew: Vec<f64>,
    h: f64,
    hmax: f64,
    rtol: f64,
    abs: Vec<f64>,
    rel: Vec<f64>,
    rejected: u64,
    /// the CPU has AVX2 and FMA: the stage loops run in the variant compiled for them
    avx2: bool,
    /// previous accepted error (PI step control) and whether the last attempt was rejected
    err_old: f64,
    last_rejected: bool,
    tableau: std::marker::PhantomData<T>,
}

impl<T: Tableau> Rk<T> {
    fn new(n: usize, h0: f64, hmax: f64, rtol: f64, abs: Vec<f64>, rel: Vec<f64>) -> Self {
        Rk {
            k: std::array::from_fn(|_| vec![0.0; n]),
            cont: std::array::from_fn(|_| vec![0.0; n]),
            tmp: vec![0.0; n],
            ynew: vec![0.0; n],
            h: h0,
            hmax,
            rtol,
            abs,
            rel,
            rejected: 0,
            #[cfg(target_arch = "x86_64")]
            avx2: std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(not(target_arch = "x86_64"))]
            avx2: false,
            err_old: 1e-4,
            last_rejected: false,
            tableau: std::marker::PhantomData,
        }
    }

    /// [`Stepper::try_step`] compiled for AVX2 and FMA (4-wide fused multiply-adds in the stage
    /// loops).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn try_step_avx2(
        &mut self,
        dy: &mut Dynamics,
        t: f64,
        y: &[f64],
        h: f64,
        limited: bool,
    ) -> Result<bool, EmptError> {
        self.step::<true>(dy, t, y, h, limited)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dense_avx2(&self, y: &[f64], th: f64, out: &mut [f64]) {
        self.dense::<true>(y, th, out)
    }

    /// One state's dense output, rounded as in the variant the CPU runs (the scalar paths:
    /// event functions, single entries).
    #[inline]
    fn eval(&self, y0: f64, c: [f64; 4], th: f64) -> f64 {
        if self.avx2 {
            T::eval::<true>(y0, c, th)
        } else {
            T::eval::<false>(y0, c, th)
        }
    }

    /// The dense output of every state, coefficients from the last step.
    #[inline(always)]
    fn dense<const F: bool>(&self, y: &[f64], th: f64, out: &mut [f64]) {
        let n = y.len();
        let [c1, c2, c3, c4] = &self.cont;
        let (c1, c2, c3, c4, out) = (&c1[..n], &c2[..n], &c3[..n], &c4[..n], &mut out[..n]);
        for i in 0..n {
            out[i] = T::eval::<F>(y[i], [c1[i], c2[i], c3[i], c4[i]], th);
        }
    }

    /// One trial step (the body of [`Stepper::try_step`], inlined into each compiled variant;
    /// `F`: fused multiply-adds).
    #[inline(always)]
    fn step<const F: bool>(
        &mut self,
        dy: &mut Dynamics,
        t: f64,
        y: &[f64],
        h: f64,
        limited: bool,
    ) -> Result<bool, EmptError> {
        let n = y.len();
        let (a, c, e) = (T::A, T::C, T::E);
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        // slices of one length, so the stage loops compile without bounds checks (and vectorise)
        let (k1, tmp, ynew) = (&mut k1[..n], &mut self.tmp[..n], &mut self.ynew[..n]);
        for i in 0..n {
            tmp[i] = madd::<F>(h, a[0][0] * k1[i], y[i]);
        }
        dy.rhs(t + c[0] * h, tmp, k2);
        let k2 = &k2[..n];
        for i in 0..n {
            tmp[i] = madd::<F>(h, dot::<F, 2>(&a[1], [k1[i], k2[i]]), y[i]);
        }
        dy.rhs(t + c[1] * h, tmp, k3);
        let k3 = &k3[..n];
        for i in 0..n {
            tmp[i] = madd::<F>(h, dot::<F, 3>(&a[2], [k1[i], k2[i], k3[i]]), y[i]);
        }
        dy.rhs(t + c[2] * h, tmp, k4);
        let k4 = &k4[..n];
        for i in 0..n {
            tmp[i] = madd::<F>(h, dot::<F, 4>(&a[3], [k1[i], k2[i], k3[i], k4[i]]), y[i]);
        }
        dy.rhs(t + c[3] * h, tmp, k5);
        let k5 = &k5[..n];
        for i in 0..n {
            tmp[i] = madd::<F>(h, dot::<F, 5>(&a[4], [k1[i], k2[i], k3[i], k4[i], k5[i]]), y[i]);
        }
        dy.rhs(t + c[4] * h, tmp, k6);
        let k6 = &k6[..n];
        // (DOPRI5's b2 = 0: adding 0 x k2 leaves every sum as it was)
        for i in 0..n {
            ynew[i] = madd::<F>(h, dot::<F, 6>(&a[5], [k1[i], k2[i], k3[i], k4[i], k5[i], k6[i]]), y[i]);
        }
        dy.rhs(t + h, ynew, k7);
        let k7 = &k7[..n];
        let (abs, rel) = (&self.abs[..n], &self.rel[..n]);
        // the scaled errors into tmp (a vector loop), then their sum of squares
        for i in 0..n {
            let err = h * dot::<F, 7>(&e, [k1[i], k2[i], k3[i], k4[i], k5[i], k6[i], k7[i]]);
            tmp[i] = err / (self.rtol * madd::<F>(rel[i], y[i].abs().max(ynew[i].abs()), abs[i]));
        }
        let err = lane_sum(tmp, |v| v * v);
        let err = (err / n as f64).sqrt();
        if !err.is_finite() {
            self.h = h * 0.2;
            self.rejected += 1;
            return Ok(false);
        }
        // PI step-size control (Hairer & Wanner's DOPRI5). Their default beta = 0.04; they note
        // that larger values (up to 0.1) stabilise the control where the step is held by
        // stability. Here it is: the 5 kHz planet modes hold the step near the stability
        // boundary, and 0.04 let it oscillate (2,925 rejections per simulated second on the
        // testbed at rtol 1e-3, against 419 with 0.08, and ~8% fewer RHS evaluations at the same
        // mesh-force error). Above ~0.11 the exponent on the current error falls below beta and
        // small errors shrink the step.
        let beta = 0.08;
        let e = err.max(1e-10);
        let fac = (0.9 * e.powf(-0.2 + 0.75 * beta) * self.err_old.powf(beta)).clamp(0.2, 5.0);
        if err <= 1.0 {
            let [c1, c2, c3, c4] = &mut self.cont;
            let (c1, c2, c3, c4) = (&mut c1[..n], &mut c2[..n], &mut c3[..n], &mut c4[..n]);
            for i in 0..n {
                let c = T::cont::<F>(h, y[i], ynew[i], [k1[i], k2[i], k3[i], k4[i], k5[i], k6[i], k7[i]]);
                c1[i] = c[0];
                c2[i] = c[1];
                c3[i] = c[2];
                c4[i] = c[3];
            }
            // an event-cut step says little about the step the error allows
            if !limited || fac < 1.0 {
                let fac = if self.last_rejected { fac.min(1.0) } else { fac };
                self.h = (h * fac).min(self.hmax);
            }
            self.err_old = e.max(1e-4);
            self.last_rejected = false;
            Ok(true)
        } else {
            self.rejected += 1;
            self.last_rejected = true;
            self.h = h * (0.9 * e.powf(-0.2)).clamp(0.2, 1.0);
            Ok(false)
        }
    }
}

impl<T: Tableau> Stepper for Rk<T> {
    fn proposed(&self) -> f64 {
        self.h.min(self.hmax)
    }
    fn try_step(&mut self, dy: &mut Dynamics, t: f64, y: &[f64], h: f64, limited: bool) -> Result<bool, EmptError> {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU has AVX2 and FMA (checked at run time in `new`)
            return unsafe { self.try_step_avx2(dy, t, y, h, limited) };
        }
        self.step::<false>(dy, t, y, h, limited)
    }
    fn y_new(&self) -> &[f64] {
        &self.ynew
    }
    fn interpolate(&self, y: &[f64], th: f64, out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `try_step`
            return unsafe { self.dense_avx2(y, th, out) };
        }
        self.dense::<false>(y, th, out)
    }
    fn interpolate_some(&self, y: &[f64], th: f64, idx: &[usize], out: &mut [f64]) {
        let [c1, c2, c3, c4] = &self.cont;
        for &i in idx {
            out[i] = self.eval(y[i], [c1[i], c2[i], c3[i], c4[i]], th);
        }
    }
    fn project(&self, y: &[f64], w: &[(usize, f64)]) -> [f64; 5] {
        let [c1, c2, c3, c4] = &self.cont;
        let mut p = [0.0; 5];
        for &(j, c) in w {
            p[0] += c * y[j];
            p[1] += c * c1[j];
            p[2] += c * c2[j];
            p[3] += c * c3[j];
            p[4] += c * c4[j];
        }
        p
    }
    fn eval_projected(&self, p: &[f64; 5], th: f64) -> f64 {
        self.eval(p[0], [p[1], p[2], p[3], p[4]], th)
    }
    fn accept(&mut self) {
        self.k.swap(0, 6); // FSAL
    }
    fn reset(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]) {
        let (first, _) = self.k.split_at_mut(1);
        dy.rhs(t, y, &mut first[0]);
    }
    fn stats(&self, s: &mut Stats) {
        s.rejected = self.rejected;
    }
}

// ---------------------------------------------------------------- generalized-alpha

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

/// Whether every entry is finite, without a branch per entry: `x * 0` is 0 for a finite `x`
/// and NaN otherwise.
fn all_finite(x: &[f64]) -> bool {
    lane_sum(x, |v| v * 0.0) == 0.0
}

/// Cubic Hermite basis at `th`: weights of the start value, start rate x h, end value and end
/// rate x h.
fn hermite(th: f64) -> [f64; 4] {
    let th1 = 1.0 - th;
    [(1.0 + 2.0 * th) * th1 * th1, th * th1 * th1, th * th * (3.0 - 2.0 * th), th * th * (th - 1.0)]
}

struct GAlpha {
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
    cache: HashMap<(crate::dynamics::Modes, u64), nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    jac_cache: HashMap<crate::dynamics::Modes, DMatrix<f64>>,
    h: f64,
    h_used: f64,
    tol: Vec<f64>,
    factorizations: u64,
    jacobians: u64,
}

impl GAlpha {
    fn new(n: usize, rho: f64, h: f64, rtol: f64, abs: &[f64]) -> Self {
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
    fn project(&self, y: &[f64], w: &[(usize, f64)]) -> [f64; 5] {
        let h = self.h_used;
        let mut p = [0.0; 5];
        for &(j, c) in w {
            p[0] += c * y[j];
            p[1] += c * h * self.ydot[j];
            p[2] += c * self.ynew[j];
            p[3] += c * h * self.z[j];
        }
        p
    }
    fn eval_projected(&self, p: &[f64; 5], th: f64) -> f64 {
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

// ---------------------------------------------------------------- driver

struct Recorder<'s> {
    chans: Vec<(Ch, usize)>,
    out: Vec<Channel>,
    need_accel: bool,
    sys: &'s System,
    ydot: Vec<f64>,
}

impl<'s> Recorder<'s> {
    fn new(sys: &'s System, names: Option<&[String]>, n_out: usize) -> Result<Self, IntegrationError> {
        let table = channel_table(sys);
        let wanted: Vec<String> = match names {
            Some(n) => n.to_vec(),
            None => table.iter().filter(|c| c.2).map(|c| c.0.clone()).collect(),
        };
        let mut chans = vec![];
        let mut out = vec![];
        for name in wanted {
            let Some((_, ch, _)) = table.iter().find(|c| c.0 == name) else {
                let known: Vec<&str> = table.iter().map(|c| c.0.as_str()).collect();
                return Err(IntegrationError::UnknownChannel { name, known: known.join(", ") });
            };
            let width = match ch {
                Ch::Iabc(_) => 3,
                Ch::Vdq(_) => 2,
                _ => 1,
            };
            chans.push((*ch, width));
            out.push(Channel { name, width, data: Vec::with_capacity(n_out * width) });
        }
        let need_accel = chans.iter().any(|c| matches!(c.0, Ch::Accel(_)));
        Ok(Recorder { chans, out, need_accel, sys, ydot: vec![0.0; sys.n_states] })
    }

    fn record(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]) {
        let sys = self.sys;
        let nf = sys.n_free;
        let (phi, w, _) = sys.profile.state(t);
        if self.need_accel {
            dy.rhs(t, y, &mut self.ydot);
        }
        let qd = |d: usize, dy: &Dynamics| -> (f64, f64, f64) {
            if d < nf {
                (y[d], y[nf + d], 0.0)
            } else {
                dy.prescribed(d, t)
            }
        };
        for (ci, &(ch, _)) in self.chans.iter().enumerate() {
            let data = &mut self.out[ci].data;
            match ch {
                Ch::Theta(d) => data.push(sys.kappa[d] * phi + qd(d, dy).0),
                Ch::Speed(d) => data.push(sys.kappa[d] * w + qd(d, dy).1),
                Ch::Accel(d) => {
                    let a = if d < nf { self.ydot[nf + d] } else { qd(d, dy).2 };
                    data.push(a + sys.kappa[d] * sys.profile.accel(t));
                }
                Ch::Id(m)
                | Ch::Iq(m)
                | Ch::Iabc(m)
                | Ch::Vdq(m)
                | Ch::Vd(m)
                | Ch::Vq(m)
                | Ch::Torque(m)
                | Ch::Encoder(m) => {
                    let mach = &sys.machines[m];
                    let (q, u, _) = qd(mach.dof, dy);
                    let theta = sys.kappa[mach.dof] * phi + q;
                    let ev = dy.machine(m, t, y, sys.kappa[mach.dof] * w + u);
                    match ch {
                        Ch::Id(_) => data.push(ev.i_d),
                        Ch::Iq(_) => data.push(ev.i_q),
                        Ch::Iabc(_) => {
                            data.extend_from_slice(&dq_to_abc_sample(ev.i_d, ev.i_q, mach.params.pole_pairs * theta))
                        }
                        Ch::Vdq(_) => data.extend_from_slice(&[ev.v_d, ev.v_q]),
                        Ch::Vd(_) => data.push(ev.v_d),
                        Ch::Vq(_) => data.push(ev.v_q),
                        Ch::Torque(_) => data.push(ev.torque),
                        _ => {
                            let ppr = mach.encoder_ppr as f64;
                            data.push((theta * ppr / (2.0 * PI)).floor() * 2.0 * PI / ppr);
                        }
                    }
                }
                Ch::Force(e)
                | Ch::Dte(e)
                | Ch::Stiffness(e)
                | Ch::Contact(e)
                | Ch::Twist(e)
                | Ch::CouplingTorque(e) => {
                    let (d, v) = dy.gap(e, t, y);
                    data.push(match ch {
                        Ch::Force(_) | Ch::CouplingTorque(_) => dy.element_force(e, d, v),
                        Ch::Dte(_) | Ch::Twist(_) => d,
                        Ch::Stiffness(_) => dy.stiffness()[e],
                        _ => dy.modes.contact[e] as f64,
                    });
                }
            }
        }
    }
}

/// Run a simulation from the steady operating point.
///
/// `progress(fraction)` is called about every 1% of simulated time; returning `false` cancels.
///
/// # Errors
/// Invalid options, unknown channels, a diverging run (with the time and the state), a step
/// size collapse or a Newton failure.
pub fn simulate(
    sys: &System,
    opts: &SimOptions,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<SimOutput, EmptError> {
    if !(opts.duration.is_finite() && opts.duration > 0.0 && opts.duration <= 1e5) {
        return Err(IntegrationError::InvalidOption {
            field: "duration".into(),
            value: opts.duration.to_string(),
            allowed: "finite, > 0 and <= 1e5 s".into(),
        }
        .into());
    }
    if !(opts.fs.is_finite() && opts.fs > 0.0 && opts.fs <= 1e8) {
        return Err(IntegrationError::InvalidOption {
            field: "fs".into(),
            value: opts.fs.to_string(),
            allowed: "finite, > 0 and <= 1e8 Hz".into(),
        }
        .into());
    }
    if let Some(dt) = opts.dt {
        if !(dt.is_finite() && dt > 0.0 && dt <= opts.duration) {
            return Err(IntegrationError::InvalidOption {
                field: "dt".into(),
                value: dt.to_string(),
                allowed: "finite, > 0 and <= duration".into(),
            }
            .into());
        }
    }
    if !(opts.rtol.is_finite() && opts.rtol >= 1e-14 && opts.rtol <= 1e-1) {
        return Err(IntegrationError::InvalidOption {
            field: "rtol".into(),
            value: opts.rtol.to_string(),
            allowed: "in [1e-14, 0.1]".into(),
        }
        .into());
    }
    let n_out_f = (opts.duration * opts.fs * (1.0 + 1e-12)).floor() + 1.0;
    if n_out_f > 2e9 {
        return Err(IntegrationError::InvalidOption {
            field: "fs".into(),
            value: opts.fs.to_string(),
            allowed: "duration x fs below 2e9 samples".into(),
        }
        .into());
    }
    if !(opts.settle.is_finite() && opts.settle >= 0.0 && opts.settle <= 1e4) {
        return Err(IntegrationError::InvalidOption {
            field: "settle".into(),
            value: opts.settle.to_string(),
            allowed: "finite, >= 0 and <= 1e4 s".into(),
        }
        .into());
    }
    let n_out = n_out_f as usize;
    let mut rec = Recorder::new(sys, opts.channels.as_deref(), n_out)?;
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
    let n = y.len();
    let mut dy = Dynamics::new(sys);
    let (abs, rel) = state_scales(sys);
    let mut stepper: Box<dyn Stepper> = match opts.method {
        Method::Dopri5 | Method::Tsit5 => {
            let hmax = opts.dt.unwrap_or(f64::INFINITY);
            let h0 = (1.0 / opts.fs).min(hmax).min(1e-5);
            if opts.method == Method::Dopri5 {
                Box::new(Rk::<Dp5>::new(n, h0, hmax, opts.rtol, abs, rel))
            } else {
                Box::new(Rk::<Ts5>::new(n, h0, hmax, opts.rtol, abs, rel))
            }
        }
        Method::GAlpha { rho_inf } => {
            let h = opts.dt.unwrap_or((1.0 / opts.fs).min(2e-5));
            Box::new(GAlpha::new(n, rho_inf, h, opts.rtol, &abs))
        }
    };
    // with a pre-roll the run starts at -settle; outputs are the samples at t >= 0
    let mut t = -opts.settle;
    dy.set_modes(t, &y);
    stepper.reset(&mut dy, t, &y);
    let mut stats = Stats::default();
    let mut t_out = Vec::with_capacity(n_out);
    let mut k_out = 0usize;
    let mut ys = vec![0.0; n];
    let mut y_cut = vec![0.0; n];
    if opts.settle == 0.0 {
        // record the t = 0 sample
        rec.record(&mut dy, 0.0, &y);
        t_out.push(0.0);
        k_out += 1;
    }
    let breakpoints: Vec<f64> = {
        let mut b: Vec<f64> = sys.profile.breakpoints().to_vec();
        if opts.settle > 0.0 {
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
    };
    let mut next_progress = 0.01;
    let h_min = 1e-14;
    let speed_limit: Vec<f64> =
        (0..sys.n_free).map(|i| 100.0 * (sys.kappa[i].abs() * sys.profile.initial_speed().abs() + 10.0)).collect();
    loop {
        let remaining = opts.duration - t;
        if remaining <= 1e-12 * opts.duration.max(1.0) {
            break;
        }
        let mut h = stepper.proposed().min(remaining);
        for &b in &breakpoints {
            if b > t + 1e-15 && b < t + h {
                h = b - t;
            }
        }
        let mut limited = h < stepper.proposed();
        let (crossing, t_new, cut) = loop {
            loop {
                if h < h_min || !h.is_finite() {
                    return Err(IntegrationError::StepSizeTooSmall { t, h }.into());
                }
                if stepper.try_step(&mut dy, t, &y, h, limited)? {
                    break;
                }
                h = stepper.proposed().min(h);
                limited = true;
            }
            // A step that passed a mode boundary is cut at the earliest root, found on its dense
            // output, and the state there is read off the same interpolant. The modes are held
            // through the step, so the right-hand side it integrated is smooth and the
            // interpolant is exact to its order up to the root. (Cutting the step at a predicted
            // event instead needed a second, tiny step to cross it: two steps per mesh switch.)
            let crossing = dy.check_step(t, &y, t + h, stepper.y_new());
            if crossing != Crossing::Passed {
                break (crossing, t + h, false);
            }
            stats.located += 1;
            let evs = dy.passed_events(t, &y, t + h, stepper.y_new());
            // Each event function on the step's dense output: a linear one (a mesh switch) as
            // one interpolated scalar, any other from the entries it reads.
            let mut located: Vec<(f64, Located)> = evs
                .iter()
                .map(|ev| match dy.linear_event(ev) {
                    Some(lin) => {
                        let p = stepper.project(&y, &lin.weights);
                        let (f0, f1) = (
                            lin.value(&sys.profile, t, stepper.eval_projected(&p, 0.0)),
                            lin.value(&sys.profile, t + h, stepper.eval_projected(&p, 1.0)),
                        );
                        // the secant's root: the order to search them in
                        let est = if f1 > f0 { t + h * (-f0 / (f1 - f0)).clamp(0.0, 1.0) } else { t };
                        (est, Located::Linear(lin, p))
                    }
                    None => (t + h, Located::General(*ev, dy.event_states(ev))),
                })
                .collect();
            located.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut t_root = t + h;
            for (_, ev) in &located {
                let f = |tau: f64, dy: &mut Dynamics, ys: &mut Vec<f64>| match ev {
                    Located::Linear(lin, p) => lin.value(&sys.profile, tau, stepper.eval_projected(p, (tau - t) / h)),
                    Located::General(ev, idx) => {
                        // only the entries the event function reads are interpolated
                        stepper.interpolate_some(&y, (tau - t) / h, idx, ys);
                        dy.event_value(ev, tau, ys)
                    }
                };
                // only the earliest root cuts the step: a function still short of its boundary
                // there crosses later, and a later step finds it
                if t_root < t + h && f(t_root, &mut dy, &mut ys) < 0.0 {
                    continue;
                }
                if let Some(r) = illinois(t, t_root, &mut dy, &mut ys, f) {
                    t_root = t_root.min(r);
                }
            }
            if t_root >= t + h {
                break (Crossing::Landed, t + h, false);
            }
            let t_cut = t_root.max(t + h_min);
            stepper.interpolate(&y, (t_cut - t) / h, &mut y_cut);
            break (Crossing::Landed, t_cut, true);
        };
        // outputs inside (t, t_new], with the modes of this step
        while k_out < n_out {
            let tk = k_out as f64 / opts.fs;
            if tk > t_new * (1.0 + 1e-14) + 1e-300 {
                break;
            }
            stepper.interpolate(&y, ((tk - t) / h).clamp(0.0, 1.0), &mut ys);
            rec.record(&mut dy, tk, &ys);
            t_out.push(tk);
            k_out += 1;
        }
        if cut {
            y.copy_from_slice(&y_cut);
        } else {
            y.copy_from_slice(stepper.y_new());
        }
        stepper.accept();
        t = t_new;
        stats.steps += 1;
        // divergence: non-finite state, or a speed deviation 100x the nominal speed
        if !all_finite(&y) {
            let i = y.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(
                IntegrationError::Diverged { t, dof: dy.state_name(i), cause: "non-finite state".into() }.into()
            );
        }
        let speeds = &y[sys.n_free..2 * sys.n_free];
        if speeds.iter().zip(&speed_limit).fold(false, |over, (u, lim)| over | (u.abs() > *lim)) {
            let i = speeds.iter().zip(&speed_limit).position(|(u, lim)| u.abs() > *lim).unwrap_or(0);
            return Err(IntegrationError::Diverged {
                t,
                dof: sys.dofs[i].name.clone(),
                cause: format!("speed deviation {:.3e} rad/s exceeds 100x the nominal speed", speeds[i]),
            }
            .into());
        }
        let at_breakpoint = breakpoints.iter().any(|&b| (b - t).abs() < 1e-13);
        // modes can change only where an event function reached a boundary (check_step sees
        // every switch that could, and every backlash gap)
        // (a cut step always restarts: its end is not the stepper's)
        if at_breakpoint {
            dy.forget_predictions();
        }
        if (crossing != Crossing::None && dy.set_modes(t, &y)) || at_breakpoint || cut {
            stats.events += 1;
            stepper.reset(&mut dy, t, &y);
        }
        let done = (t + opts.settle) / (opts.duration + opts.settle);
        if done >= next_progress {
            next_progress = (done + 0.01).min(1.0 + 1e-9);
            if !progress(done) {
                return Err(IntegrationError::Cancelled { t }.into());
            }
        }
    }
    // pad any last sample lost to rounding at the very end
    while k_out < n_out {
        let tk = k_out as f64 / opts.fs;
        rec.record(&mut dy, tk, &y);
        t_out.push(tk);
        k_out += 1;
    }
    stats.rhs = dy.n_rhs;
    stepper.stats(&mut stats);
    progress(1.0);
    Ok(SimOutput { t: t_out, fs: opts.fs, channels: rec.out, stats, method: opts.method.name() })
}

/// An event function passed by a trial step, ready for the root finder.
enum Located {
    /// linear in the state: its dense-output coefficients ([`Stepper::project`])
    Linear(LinearEvent, [f64; 5]),
    /// any other, with the state entries it reads
    General(EventFn, Vec<usize>),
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
    let tol = 1e-15f64.max(4.0 * f64::EPSILON * b.abs());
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
