//! The equations of motion in deviation coordinates, the piecewise-constant element states
//! (mesh stiffness segments, fault windows, backlash contact) and their event functions.
//!
//! Coordinates: every absolute angle is `theta_i = kappa_i Phi(t) + q_i` with `Phi` the nominal
//! angle of the reference (closed form from the speed profile) and `kappa` the rigid-body mode.
//! The state is `y = [q (free DOFs), u = q' (free DOFs), machine states]`. Since `a^T kappa = 0`
//! for every element, deflections are `a^T q`: microns stay microns however long the run.
//!
//! One concept per file, all of them methods of [`Dynamics`]:
//! - [`force`]: element deflections and forces, the stiffness from the modes, and the assembled
//!   (CSR or dense) force matrix of the plain elements;
//! - [`rhs`]: the machine equations and the right-hand side `ydot = f(t, y)`;
//! - [`events`]: switch angles, backlash gaps, mode setting and the event functions a step
//!   may pass ([`Crossing`], [`EventFn`], [`LinearEvent`]);
//! - [`simd`]: the AVX2/FMA kernels, with a portable fallback of the same API.

mod events;
mod force;
mod rhs;
pub(crate) mod simd;

pub(crate) use events::floor;
pub use events::{Crossing, EventFn, LinearEvent};

use crate::system::{MachineDrive, System};
use force::{AssembledElement, DenseForce, ForceMatrix, SlotTerms};

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;
/// Angle tolerance (rad of the switch angle) within which a boundary counts as reached.
pub const ANGLE_TOL: f64 = 1e-9;
/// Deflection tolerance (m) for backlash boundaries.
pub const GAP_TOL: f64 = 1e-13;
/// Events closer in time than this are treated as simultaneous.
pub const EVENT_GROUP_TIME: f64 = 1e-10;

/// The discrete state of every switching element.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Modes {
    pub seg: Vec<u16>,
    /// backlash elements: -1, 0, +1; elements without backlash: 1
    pub contact: Vec<i8>,
}

/// Outputs of a machine at one instant.
#[derive(Debug, Clone, Copy, Default)]
pub struct MachineEval {
    pub i_d: f64,
    pub i_q: f64,
    pub v_d: f64,
    pub v_q: f64,
    pub torque: f64,
    pub rates: [f64; 5],
}

/// Evaluates the right-hand side for given modes; holds the scratch buffers (no allocation in
/// the step loop).
#[derive(Debug, Clone)]
pub struct Dynamics<'a> {
    pub sys: &'a System,
    pub modes: Modes,
    /// current stiffness of every element (from `modes`); read with [`Self::stiffness`], set
    /// with [`Self::set_stiffness`] so the assembled matrices follow
    kel: Vec<f64>,
    q: Vec<f64>,
    u: Vec<f64>,
    force: Vec<f64>,
    /// the earliest absolute time each switch may reach its next boundary: the prediction at
    /// the present rate less how far it may be off (5% of its horizon, for the switch-angle rate
    /// deviates from the nominal by a fraction of a percent under vibration, plus what the
    /// nominal acceleration gains over it). A prediction far ahead of the step is reused (the
    /// nominal rotation dominates every switch angle); NaN = stale
    t_near: Vec<f64>,
    /// the least `t_near` of the active switches after the last complete scan (-inf: unknown);
    /// a step that ends well before it checks no switch
    near_min: f64,
    /// the event functions the last `check_step` passed
    passed: Vec<EventFn>,
    /// the time, state fingerprint and next switch time of the last `set_modes`
    next_switch: (f64, u64, f64),
    /// the switch angles met at the last two states scanned (a step's end is the next step's
    /// start, and `set_modes` reads the state the scan of its step ended on)
    angles: [events::AngleSlot; 2],
    /// which of `angles` was used last (the other is the one to reuse)
    angles_last: usize,
    /// deflection rows flattened (element e: entries row_start[e]..row_start[e+1])
    row_start: Vec<usize>,
    row_dof: Vec<usize>,
    row_coef: Vec<f64>,
    /// the plain elements, whose forces on the free DOFs are assembled into `mat` (stiffness
    /// refreshed with the modes, damping constant)
    assembled: Vec<AssembledElement>,
    mat: ForceMatrix,
    /// the terms of each stiffness entry, for refreshing only those of changed elements
    slot_terms: SlotTerms,
    /// whether `mat` (and `dense`) hold the stiffness of `kel` (after a whole assembly)
    k_assembled: bool,
    /// the elements whose stiffness the last refresh changed (scratch)
    changed: Vec<usize>,
    /// per switch, the elements whose stiffness law reads its segment
    switch_elements: Vec<Vec<usize>>,
    /// the switches whose segment the last `set_modes` changed (scratch)
    changed_switches: Vec<usize>,
    /// the same forces as a dense column-major `-[K C]` for small models on CPUs with AVX2 and
    /// FMA (used when every DOF is free and every element is assembled)
    dense: Option<DenseForce>,
    /// elements with a transmission error or backlash: evaluated one by one
    general: Vec<usize>,
    /// the elements with a smooth stiffness law (refreshed from the state at each event)
    smooth: Vec<usize>,
    /// the switches whose next-boundary time a search has to compute (scratch)
    candidates: Vec<events::Earliest>,
    /// 1 / inertia of every free DOF
    inv_inertia: Vec<f64>,
    pub n_rhs: u64,
}

impl<'a> Dynamics<'a> {
    pub fn new(sys: &'a System) -> Self {
        let n = sys.dofs.len();
        let modes = Modes {
            seg: vec![0; sys.switches.len()],
            contact: sys.elements.iter().map(|e| if e.half_backlash > 0.0 { 0 } else { 1 }).collect(),
        };
        let mut d = Dynamics {
            sys,
            modes,
            kel: vec![0.0; sys.elements.len()],
            q: vec![0.0; n],
            u: vec![0.0; n],
            force: vec![0.0; n],
            t_near: vec![f64::NAN; sys.switches.len()],
            near_min: f64::NEG_INFINITY,
            passed: Vec::new(),
            next_switch: (f64::NAN, 0, f64::INFINITY),
            angles: [events::AngleSlot::new(sys.switches.len()), events::AngleSlot::new(sys.switches.len())],
            angles_last: 0,
            row_start: std::iter::once(0)
                .chain(sys.elements.iter().scan(0, |acc, e| {
                    *acc += e.row.len();
                    Some(*acc)
                }))
                .collect(),
            row_dof: sys.elements.iter().flat_map(|e| e.row.iter().map(|r| r.0)).collect(),
            row_coef: sys.elements.iter().flat_map(|e| e.row.iter().map(|r| r.1)).collect(),
            assembled: vec![],
            mat: ForceMatrix::default(),
            slot_terms: SlotTerms::default(),
            k_assembled: false,
            changed: vec![],
            switch_elements: {
                let mut v = vec![vec![]; sys.switches.len()];
                for (i, e) in sys.elements.iter().enumerate() {
                    let reads: Vec<usize> = match &e.law {
                        crate::system::StiffnessLaw::Constant(_) => vec![],
                        crate::system::StiffnessLaw::Switched { switch, faults, .. } => {
                            std::iter::once(*switch).chain(faults.iter().map(|f| f.switch)).collect()
                        }
                        crate::system::StiffnessLaw::Smooth { switch, faults, .. } => {
                            std::iter::once(*switch).chain(faults.iter().map(|f| f.switch)).collect()
                        }
                    };
                    for s in reads {
                        if !v[s].contains(&i) {
                            v[s].push(i);
                        }
                    }
                }
                v
            },
            changed_switches: vec![],
            dense: None,
            general: vec![],
            smooth: (0..sys.elements.len())
                .filter(|&i| matches!(sys.elements[i].law, crate::system::StiffnessLaw::Smooth { .. }))
                .collect(),
            candidates: vec![],
            inv_inertia: sys.dofs.iter().take(sys.n_free).map(|d| 1.0 / d.inertia).collect(),
            n_rhs: 0,
        };
        // plain elements (no transmission error, no backlash) are linear in (q, u): assembled
        // (a smooth stiffness law follows the state between events: evaluated one by one too)
        let (plain, general): (Vec<usize>, Vec<usize>) = (0..sys.elements.len()).partition(|&i| {
            let e = &sys.elements[i];
            e.te.is_empty() && e.half_backlash == 0.0 && !matches!(e.law, crate::system::StiffnessLaw::Smooth { .. })
        });
        let (mat, assembled) = ForceMatrix::pattern(sys, &plain);
        // the RHS loop indexes q and u by these columns unchecked
        assert!(mat.col.iter().all(|&j| j < n), "element rows index the DOFs");
        d.mat = mat;
        for ae in &assembled {
            ae.scatter(sys.elements[ae.element].damping, &mut d.mat.c);
        }
        d.slot_terms = SlotTerms::new(&d.mat, &assembled, sys.elements.len());
        d.assembled = assembled;
        d.general = general;
        if sys.n_free == n && d.general.is_empty() {
            d.dense = DenseForce::new(&d.mat, n);
        }
        d.refresh_stiffness();
        d
    }

    /// Whether the forces of the assembled elements go through the dense AVX2/FMA product
    /// (small models with every DOF free and every element assembled, on CPUs that have both).
    #[must_use]
    pub fn dense_force(&self) -> bool {
        self.dense.is_some()
    }

    /// Use the CSR pass even where the dense product applies (to compare the two).
    pub fn disable_dense_force(&mut self) {
        self.dense = None;
    }

    /// Prescribed deviation (q, u, u') of a kinematically driven DOF at time t.
    #[inline]
    pub fn prescribed(&self, dof: usize, t: f64) -> (f64, f64, f64) {
        match &self.sys.dofs[dof].prescribed {
            Some(p) => {
                let w = self.sys.profile.speed(t) * self.sys.kappa[dof];
                let phi = self.sys.profile.angle(t) * self.sys.kappa[dof];
                if w.abs() < 1e-12 || p.amplitude == 0.0 {
                    return (0.0, 0.0, 0.0);
                }
                let om = p.order * w;
                let (s, c) = (p.order * phi).sin_cos();
                (p.amplitude / om * s, p.amplitude * c, -p.amplitude * om * s)
            }
            None => (0.0, 0.0, 0.0),
        }
    }

    fn load_coordinates(&mut self, t: f64, y: &[f64]) {
        let nf = self.sys.n_free;
        self.q[..nf].copy_from_slice(&y[..nf]);
        self.u[..nf].copy_from_slice(&y[nf..2 * nf]);
        for d in nf..self.sys.dofs.len() {
            let (q, u, _) = self.prescribed(d, t);
            self.q[d] = q;
            self.u[d] = u;
        }
    }

    /// Name of the state with index i (for divergence messages).
    #[must_use]
    pub fn state_name(&self, i: usize) -> String {
        let nf = self.sys.n_free;
        if i < nf {
            format!("{} (angle)", self.sys.dofs[i].name)
        } else if i < 2 * nf {
            format!("{} (speed)", self.sys.dofs[i - nf].name)
        } else {
            for m in &self.sys.machines {
                if i >= m.state && i < m.state + m.n_states() {
                    let k = if matches!(m.drive, MachineDrive::Engine { .. }) {
                        ["torque", "delay_state", "governor_integrator", "", ""]
                    } else {
                        ["flux_d", "flux_q", "speed_integrator", "current_d_integrator", "current_q_integrator"]
                    };
                    return format!("{} ({})", m.name, k[i - m.state]);
                }
            }
            format!("state {i}")
        }
    }
}
