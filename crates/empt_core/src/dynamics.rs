//! The equations of motion in deviation coordinates, the piecewise-constant element states
//! (mesh stiffness segments, fault windows, backlash contact) and their event functions.
//!
//! Coordinates: every absolute angle is `theta_i = kappa_i Phi(t) + q_i` with `Phi` the nominal
//! angle of the reference (closed form from the speed profile) and `kappa` the rigid-body mode.
//! The state is `y = [q (free DOFs), u = q' (free DOFs), machine states]`. Since `a^T kappa = 0`
//! for every element, deflections are `a^T q`: microns stay microns however long the run.

use crate::model::{MachineDrive, StiffnessLaw, System};
use std::f64::consts::PI;

const TWO_PI: f64 = 2.0 * PI;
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
    /// deflection rows flattened (element e: entries row_start[e]..row_start[e+1])
    row_start: Vec<usize>,
    row_dof: Vec<usize>,
    row_coef: Vec<f64>,
    /// the plain elements, whose forces on the free DOFs are assembled into `mat` (stiffness
    /// refreshed with the modes, damping constant)
    assembled: Vec<AssembledElement>,
    mat: ForceMatrix,
    /// the same forces as a dense column-major `-[K C]` for small models on CPUs with AVX2 and
    /// FMA (used when every DOF is free and every element is assembled)
    dense: Option<DenseForce>,
    /// elements with a transmission error or backlash: evaluated one by one
    general: Vec<usize>,
    /// 1 / inertia of every free DOF
    inv_inertia: Vec<f64>,
    pub n_rhs: u64,
}

/// A plain element (force `k d + c d'`, `d = a^T q`) and, for each pair (a, b) of its row
/// entries (row-major, `len x len`), the slot of `K[a][b]` in the assembled matrix (`None` if
/// row a is a prescribed DOF).
#[derive(Debug, Clone)]
struct AssembledElement {
    element: usize,
    coef: Vec<f64>,
    slot: Vec<Option<usize>>,
}

impl AssembledElement {
    /// Add `value * a a^T` (the element's stiffness or damping pattern) into `target`.
    fn scatter(&self, value: f64, target: &mut [f64]) {
        let n = self.coef.len();
        for (ab, slot) in self.slot.iter().enumerate() {
            if let Some(s) = *slot {
                target[s] += value * self.coef[ab / n] * self.coef[ab % n];
            }
        }
    }
}

/// `K` and `C` of the plain elements, rows = free DOFs, columns = all DOFs, in CSR: the
/// plain elements' generalised forces are `-(K q + C u)`. A planetary stage couples each planet
/// with its sun and carrier only, so the pattern stays sparse (nnz ~ 4 per DOF) for long chains.
#[derive(Debug, Clone, Default)]
struct ForceMatrix {
    start: Vec<usize>,
    col: Vec<usize>,
    k: Vec<f64>,
    c: Vec<f64>,
}

impl ForceMatrix {
    /// The pattern of the given elements' rows, and the elements with their slots in it (values
    /// zero).
    fn pattern(sys: &System, elements: &[usize]) -> (ForceMatrix, Vec<AssembledElement>) {
        let nf = sys.n_free;
        let mut cols: Vec<Vec<usize>> = vec![vec![]; nf];
        for &e in elements {
            for &(i, _) in &sys.elements[e].row {
                for &(j, _) in &sys.elements[e].row {
                    if i < nf && !cols[i].contains(&j) {
                        cols[i].push(j);
                    }
                }
            }
        }
        let mut m = ForceMatrix::default();
        m.start.push(0);
        for c in &mut cols {
            c.sort_unstable();
            m.col.extend_from_slice(c);
            m.start.push(m.col.len());
        }
        m.k = vec![0.0; m.col.len()];
        m.c = vec![0.0; m.col.len()];
        let slot_of = |i: usize, j: usize| -> Option<usize> {
            (i < nf).then(|| {
                let (a, b) = (m.start[i], m.start[i + 1]);
                a + m.col[a..b].binary_search(&j).expect("pattern holds every pair")
            })
        };
        let assembled = elements
            .iter()
            .map(|&e| {
                let row = &sys.elements[e].row;
                AssembledElement {
                    element: e,
                    coef: row.iter().map(|r| r.1).collect(),
                    slot: row
                        .iter()
                        .flat_map(|&(i, _)| row.iter().map(move |&(j, _)| (i, j)))
                        .map(|(i, j)| slot_of(i, j))
                        .collect(),
                }
            })
            .collect();
        (m, assembled)
    }
}

/// The assembled forces as one dense, column-major matrix `-[K C]` (rows padded to a multiple of
/// 4) applied to `[q; u]` with AVX2 and FMA: for the small models this is meant for (up to 32
/// free DOFs; the testbed has 13) the dense product in 4-wide fused multiply-adds costs fewer
/// instructions than the CSR pass, whose cost is in its index loads.
#[derive(Debug, Clone)]
struct DenseForce {
    /// padded row count
    rows: usize,
    nf: usize,
    m: Vec<f64>,
}

impl DenseForce {
    /// `None` above 32 free DOFs or without AVX2 and FMA.
    fn new(mat: &ForceMatrix, nf: usize) -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        {
            let rows = nf.div_ceil(4) * 4;
            if nf == 0
                || rows > 32
                || !std::arch::is_x86_feature_detected!("avx2")
                || !std::arch::is_x86_feature_detected!("fma")
            {
                return None;
            }
            let mut d = DenseForce { rows, nf, m: vec![0.0; rows * 2 * nf] };
            for i in 0..nf {
                for s in mat.start[i]..mat.start[i + 1] {
                    d.m[(nf + mat.col[s]) * rows + i] = -mat.c[s];
                }
            }
            d.load(mat);
            Some(d)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (mat, nf);
            None
        }
    }

    /// Copy the stiffness columns from the CSR matrix.
    fn load(&mut self, mat: &ForceMatrix) {
        let (rows, nf) = (self.rows, self.nf);
        self.m[..rows * nf].iter_mut().for_each(|x| *x = 0.0);
        for i in 0..nf {
            for s in mat.start[i]..mat.start[i + 1] {
                self.m[mat.col[s] * rows + i] = -mat.k[s];
            }
        }
    }

    /// `force = -(K q + C u)` with `qu = [q; u]`.
    fn apply(&self, qu: &[f64], force: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            assert!(qu.len() == 2 * self.nf && force.len() == self.nf && self.m.len() == self.rows * qu.len());
            // SAFETY: `new` returned Some only on a CPU with AVX2 and FMA
            unsafe {
                match self.rows {
                    4 => self.apply_fma::<1>(qu, force),
                    8 => self.apply_fma::<2>(qu, force),
                    12 => self.apply_fma::<3>(qu, force),
                    16 => self.apply_fma::<4>(qu, force),
                    20 => self.apply_fma::<5>(qu, force),
                    24 => self.apply_fma::<6>(qu, force),
                    28 => self.apply_fma::<7>(qu, force),
                    _ => self.apply_fma::<8>(qu, force),
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("DenseForce is built on x86_64 only {qu:?} {force:?}");
    }

    /// The product with `V` 4-wide vectors per column (`rows = 4 V`, fixed at compile time), so
    /// the accumulators stay in registers: per column one broadcast and `V` fused multiply-adds.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn apply_fma<const V: usize>(&self, qu: &[f64], force: &mut [f64]) {
        use std::arch::x86_64::{
            _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd,
        };
        debug_assert!(4 * V == self.rows && self.m.len() == self.rows * qu.len() && force.len() <= self.rows);
        let mut acc = [_mm256_setzero_pd(); V];
        let mut p = self.m.as_ptr();
        for &x in qu {
            let xv = _mm256_set1_pd(x);
            for (v, a) in acc.iter_mut().enumerate() {
                // SAFETY: column j of `m` is m[4 V j .. 4 V (j + 1)], and m.len() = 4 V qu.len()
                // (asserted in `apply`)
                *a = _mm256_fmadd_pd(unsafe { _mm256_loadu_pd(p.add(4 * v)) }, xv, *a);
            }
            p = unsafe { p.add(4 * V) };
        }
        let mut out = [0.0f64; 32];
        for (v, a) in acc.iter().enumerate() {
            // SAFETY: 4 V <= 32
            unsafe { _mm256_storeu_pd(out.as_mut_ptr().add(4 * v), *a) };
        }
        force.copy_from_slice(&out[..force.len()]);
    }
}

/// Where an event function stands at the end of a trial step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crossing {
    /// no boundary reached
    None,
    /// a boundary reached within tolerance: accept the step and switch
    Landed,
    /// a boundary passed by more than the tolerance at fraction-unknown time: locate the root
    Passed,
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
            dense: None,
            general: vec![],
            inv_inertia: sys.dofs.iter().take(sys.n_free).map(|d| 1.0 / d.inertia).collect(),
            n_rhs: 0,
        };
        // plain elements (no transmission error, no backlash) are linear in (q, u): assembled
        let (plain, general): (Vec<usize>, Vec<usize>) = (0..sys.elements.len())
            .partition(|&i| sys.elements[i].te.is_empty() && sys.elements[i].half_backlash == 0.0);
        let (mat, assembled) = ForceMatrix::pattern(sys, &plain);
        // the RHS loop indexes q and u by these columns unchecked
        assert!(mat.col.iter().all(|&j| j < n), "element rows index the DOFs");
        d.mat = mat;
        for ae in &assembled {
            ae.scatter(sys.elements[ae.element].damping, &mut d.mat.c);
        }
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

    /// Current stiffness of every element.
    #[must_use]
    pub fn stiffness(&self) -> &[f64] {
        &self.kel
    }

    /// Override the element stiffnesses (linearisation at mean stiffness, say); the modes are
    /// left as they are until the next [`Self::set_modes`].
    pub fn set_stiffness(&mut self, kel: &[f64]) {
        self.kel.copy_from_slice(kel);
        self.assemble_stiffness();
    }

    fn assemble_stiffness(&mut self) {
        self.mat.k.iter_mut().for_each(|x| *x = 0.0);
        for ae in &self.assembled {
            ae.scatter(self.kel[ae.element], &mut self.mat.k);
        }
        if let Some(dense) = &mut self.dense {
            dense.load(&self.mat);
        }
    }

    /// Recompute element stiffnesses from the modes.
    pub fn refresh_stiffness(&mut self) {
        for (i, e) in self.sys.elements.iter().enumerate() {
            self.kel[i] = match &e.law {
                StiffnessLaw::Constant(k) => *k,
                StiffnessLaw::Switched { switch, levels, faults } => {
                    let seg = self.modes.seg[*switch] as usize;
                    let base = levels[seg.min(levels.len() - 1)];
                    let mut k = base;
                    for f in faults {
                        if self.modes.seg[f.switch] == 0 {
                            // the drop depends on the contact zone: double contact at above-mean levels
                            k -= if base > e.mean_k { f.drop_double } else { f.drop_single };
                        }
                    }
                    k.max(0.0)
                }
            };
        }
        self.assemble_stiffness();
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

    /// Deflection and its rate of element `e` (transmission error subtracted).
    #[inline]
    pub fn deflection(&self, e: usize, phi: f64, w: f64) -> (f64, f64) {
        self.deflection_in(e, &self.q, &self.u, phi, w)
    }

    /// [`Self::deflection`] from the coordinates `q`, `u` (of every DOF the element reads).
    #[inline]
    fn deflection_in(&self, e: usize, q: &[f64], u: &[f64], phi: f64, w: f64) -> (f64, f64) {
        let el = &self.sys.elements[e];
        let mut d = 0.0;
        let mut v = 0.0;
        for &(j, c) in &el.row {
            d += c * q[j];
            v += c * u[j];
        }
        for te in &el.te {
            let (s, c) = (te.rate * phi + te.phase).sin_cos();
            d -= te.amplitude * s;
            v -= te.amplitude * te.rate * w * c;
        }
        (d, v)
    }

    /// Elastic + dissipative force of an element along its deflection, (4.5) with backlash.
    #[inline]
    pub fn element_force(&self, e: usize, d: f64, v: f64) -> f64 {
        let el = &self.sys.elements[e];
        let k = self.kel[e];
        if el.half_backlash > 0.0 {
            match self.modes.contact[e] {
                1 => k * (d - el.half_backlash) + el.damping * v,
                -1 => k * (d + el.half_backlash) + el.damping * v,
                _ => {
                    if el.damping_in_gap {
                        el.damping * v
                    } else {
                        0.0
                    }
                }
            }
        } else {
            k * d + el.damping * v
        }
    }

    /// Machine equations at absolute mechanical speed `w_m`.
    // inlined into the right-hand side, where only the torque and the rates are read
    #[inline(always)]
    pub fn machine(&self, mi: usize, t: f64, y: &[f64], w_m: f64) -> MachineEval {
        let m = &self.sys.machines[mi];
        let p = &m.params;
        let w_r = p.pole_pairs * w_m;
        match &m.drive {
            MachineDrive::TorqueSource { torque } => MachineEval { torque: *torque, ..Default::default() },
            MachineDrive::Engine { profile, gain, delay, time_constant, kp, ki, friction, pulsation } => {
                let s = m.state;
                let (te, z, xi) = (y[s], y[s + 1], y[s + 2]);
                let e_w = profile.speed(t) - w_m;
                let fuel = kp * e_w + xi; // Y, fuel index
                let u = gain * fuel;
                // e^{-tau s} ~ (1 - tau s/2)/(1 + tau s/2) = -1 + 2/(1 + tau s/2)
                let (ud, dz) = if *delay > 0.0 { (2.0 * z - u, (u - z) / (0.5 * delay)) } else { (u, 0.0) };
                let mut torque = te - friction * w_m;
                let theta = self.sys.kappa[m.dof] * self.sys.profile.angle(t);
                for h in pulsation {
                    torque += h[1] * (h[0] * theta + h[2]).cos();
                }
                // i_q carries the fuel index for the `fuel` channel
                MachineEval {
                    i_q: fuel,
                    torque,
                    rates: [(ud - te) / time_constant, dz, ki * e_w, 0.0, 0.0],
                    ..Default::default()
                }
            }
            MachineDrive::Resistive { resistance } => {
                let (ld, lq) = (y[m.state], y[m.state + 1]);
                let (i_d, i_q) = p.currents(ld, lq);
                let (v_d, v_q) = (-resistance * i_d, -resistance * i_q);
                let (dld, dlq) = p.flux_rates_at(ld, lq, i_d, i_q, v_d, v_q, w_r);
                MachineEval { i_d, i_q, v_d, v_q, torque: p.torque(i_d, i_q), rates: [dld, dlq, 0.0, 0.0, 0.0] }
            }
            MachineDrive::VectorControl { profile, speed_kp, speed_ki, kp_d, ki_d, kp_q, ki_q, v_max } => {
                let s = m.state;
                let (ld, lq, xw, xd, xq) = (y[s], y[s + 1], y[s + 2], y[s + 3], y[s + 4]);
                let (i_d, i_q) = p.currents(ld, lq);
                // the machine's own speed command
                let e_w = profile.speed(t) - w_m;
                let iq_ref = speed_kp * e_w + xw;
                let (e_d, e_q) = (-i_d, iq_ref - i_q);
                // PI + back-EMF decoupling (2.14)
                let mut v_d = kp_d * e_d + xd - w_r * p.lq * i_q;
                let mut v_q = kp_q * e_q + xq + w_r * (p.ld * i_d + p.flux);
                let mag = (v_d * v_d + v_q * v_q).sqrt();
                if mag > *v_max {
                    v_d *= v_max / mag;
                    v_q *= v_max / mag;
                }
                let (dld, dlq) = p.flux_rates_at(ld, lq, i_d, i_q, v_d, v_q, w_r);
                MachineEval {
                    i_d,
                    i_q,
                    v_d,
                    v_q,
                    torque: p.torque(i_d, i_q),
                    rates: [dld, dlq, speed_ki * e_w, ki_d * e_d, ki_q * e_q],
                }
            }
        }
    }

    /// `ydot = f(t, y)` with the current modes.
    pub fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) {
        self.n_rhs += 1;
        let sys = self.sys;
        let nf = sys.n_free;
        // with every DOF free and every element in the assembled matrix, q and u are read from
        // y in place (no copy into the scratch coordinates)
        let direct = nf == sys.dofs.len() && self.general.is_empty();
        if !direct {
            self.load_coordinates(t, y);
        }
        let (phi, w, alpha) = sys.profile.state(t);
        self.force[nf..].iter_mut().for_each(|f| *f = 0.0);
        let (q, u): (&[f64], &[f64]) = if direct { (&y[..nf], &y[nf..2 * nf]) } else { (&self.q[..], &self.u[..]) };
        if let (true, Some(dense)) = (direct, &self.dense) {
            dense.apply(&y[..2 * nf], &mut self.force[..nf]);
        } else {
            let m = &self.mat;
            let force = &mut self.force[..nf];
            let (start, col, mk, mc) = (&m.start[..=nf], &m.col[..], &m.k[..], &m.c[..]);
            assert!(u.len() == q.len() && mk.len() == col.len() && mc.len() == col.len());
            debug_assert!(col.iter().all(|&j| j < q.len()) && start[nf] == col.len());
            for i in 0..nf {
                let (mut f, a, b) = (0.0, start[i], start[i + 1]);
                for s in a..b {
                    // SAFETY: start is non-decreasing up to col.len() (built in `pattern`), every
                    // column is < q.len() = u.len() (asserted above)
                    unsafe {
                        let j = *col.get_unchecked(s);
                        f += *mk.get_unchecked(s) * *q.get_unchecked(j) + *mc.get_unchecked(s) * *u.get_unchecked(j);
                    }
                }
                force[i] = -f;
            }
        }
        for &e in &self.general {
            let (d, v) = self.deflection(e, phi, w);
            let f = self.element_force(e, d, v);
            for k in self.row_start[e]..self.row_start[e + 1] {
                self.force[self.row_dof[k]] -= self.row_coef[k] * f;
            }
        }
        for dr in &sys.drags {
            let wa = sys.kappa[dr.dof] * w + u[dr.dof];
            self.force[dr.dof] -= dr.model.torque(wa);
        }
        for tq in &sys.torques {
            let mut tt = tq.mean;
            for h in &tq.harmonics {
                tt += h[1] * (h[0] * sys.kappa[tq.dof] * phi + h[2]).cos();
            }
            self.force[tq.dof] += tt;
        }
        for mi in 0..sys.machines.len() {
            let m = &sys.machines[mi];
            let wm = sys.kappa[m.dof] * w + u[m.dof];
            let ev = self.machine(mi, t, y, wm);
            self.force[m.dof] += ev.torque;
            let ns = m.n_states();
            for (d, r) in ydot[m.state..m.state + ns].iter_mut().zip(ev.rates) {
                *d = r;
            }
        }
        ydot[..nf].copy_from_slice(&y[nf..2 * nf]);
        let acc = &mut ydot[nf..2 * nf];
        if alpha == 0.0 {
            for ((a, f), m) in acc.iter_mut().zip(&self.force[..nf]).zip(&self.inv_inertia) {
                *a = f * m;
            }
        } else {
            for (((a, f), m), kap) in acc.iter_mut().zip(&self.force[..nf]).zip(&self.inv_inertia).zip(&sys.kappa) {
                *a = f * m - kap * alpha;
            }
        }
    }

    /// Drop every switch-time prediction (the nominal acceleration jumped: a profile breakpoint).
    pub fn forget_predictions(&mut self) {
        self.t_near.iter_mut().for_each(|x| *x = f64::NAN);
        self.near_min = f64::NEG_INFINITY;
    }

    /// Unreduced switch angle and its rate.
    #[inline]
    pub fn switch_angle(&self, s: usize, t: f64, y: &[f64]) -> (f64, f64) {
        let (phi, w, _) = self.sys.profile.state(t);
        self.switch_angle_at(s, t, phi, w, y)
    }

    /// [`Self::switch_angle`] with the nominal angle and speed at `t` given.
    #[inline]
    pub fn switch_angle_at(&self, s: usize, t: f64, phi: f64, w: f64, y: &[f64]) -> (f64, f64) {
        let sw = &self.sys.switches[s];
        let nf = self.sys.n_free;
        let mut a = sw.kappa_coef * phi + sw.offset;
        let mut r = sw.kappa_coef * w;
        for &(j, c) in &sw.coef {
            if j < nf {
                a += c * y[j];
                r += c * y[nf + j];
            } else {
                let (q, u, _) = self.prescribed(j, t);
                a += c * q;
                r += c * u;
            }
        }
        (a, r)
    }

    /// Backlash deflection and rate of element e.
    pub fn gap(&mut self, e: usize, t: f64, y: &[f64]) -> (f64, f64) {
        let (phi, w, _) = self.sys.profile.state(t);
        let nf = self.sys.n_free;
        if nf == self.sys.dofs.len() {
            // every DOF free: read q and u in place
            return self.deflection_in(e, &y[..nf], &y[nf..2 * nf], phi, w);
        }
        self.load_coordinates(t, y);
        self.deflection(e, phi, w)
    }

    /// Set every mode from the state, taking at a boundary the mode the motion enters.
    pub fn set_modes(&mut self, t: f64, y: &[f64]) -> bool {
        let mut changed = false;
        for s in 0..self.sys.switches.len() {
            if !self.sys.switches[s].active {
                continue;
            }
            let (a, r) = self.switch_angle(s, t, y);
            let nudge = r.signum() * ANGLE_TOL.max(r.abs() * EVENT_GROUP_TIME);
            let x = reduce(a + nudge);
            let seg = self.sys.switches[s].segment_of(x) as u16;
            if seg != self.modes.seg[s] {
                changed = true;
                // a switch's prediction is of its angle, which a mode change elsewhere does not
                // move by more than the margin: only this one is stale
                self.t_near[s] = f64::NAN;
                self.near_min = f64::NEG_INFINITY;
            }
            self.modes.seg[s] = seg;
        }
        for e in 0..self.sys.elements.len() {
            let b = self.sys.elements[e].half_backlash;
            if b > 0.0 {
                let (d, v) = self.gap(e, t, y);
                let dn = d + v.signum() * GAP_TOL.max(v.abs() * EVENT_GROUP_TIME);
                let c = if dn > b {
                    1
                } else if dn < -b {
                    -1
                } else {
                    0
                };
                changed |= c != self.modes.contact[e];
                self.modes.contact[e] = c;
            }
        }
        if changed {
            self.refresh_stiffness();
        }
        changed
    }

    /// Distance (along the motion) from a switch angle to its next boundary, and that boundary's
    /// unreduced angle.
    fn next_boundary(&self, s: usize, a: f64, r: f64) -> (f64, f64) {
        let sw = &self.sys.switches[s];
        let x = reduce(a);
        let nudge = ANGLE_TOL.max(r.abs() * EVENT_GROUP_TIME);
        let bps = &sw.breakpoints;
        if r >= 0.0 {
            let mut best = f64::INFINITY;
            for &b in bps {
                // ahead along the motion in [0, 2 pi); a boundary just passed (within the
                // nudge, also across the wrap at 0 = 2 pi) is a turn away
                let mut dist = b - x;
                if dist < 0.0 {
                    dist += TWO_PI;
                }
                if dist <= nudge {
                    dist += TWO_PI;
                }
                best = best.min(dist);
            }
            (best, a + best)
        } else {
            let mut best = f64::INFINITY;
            for &b in bps {
                let mut dist = x - b;
                if dist < 0.0 {
                    dist += TWO_PI;
                }
                if dist <= nudge {
                    dist += TWO_PI;
                }
                best = best.min(dist);
            }
            (best, a - best)
        }
    }

    /// Classify where the event functions stand at the end of a trial step from (t0, y0) to
    /// (t1, y1) with the modes held; returns the worst case.
    pub fn check_step(&mut self, t0: f64, y0: &[f64], t1: f64, y1: &[f64]) -> Crossing {
        self.scan_step(t0, y0, t1, y1, None)
    }

    /// The event functions a trial step passed beyond tolerance, each with the boundary it
    /// passed, for the root finder.
    pub fn passed_events(&mut self, t0: f64, y0: &[f64], t1: f64, y1: &[f64]) -> Vec<EventFn> {
        let mut out = vec![];
        self.scan_step(t0, y0, t1, y1, Some(&mut out));
        out
    }

    /// One pass over every event function: the worst crossing, and (if `passed` is given) every
    /// function passed beyond tolerance. Without `passed` it stops at the first pass.
    fn scan_step(
        &mut self,
        t0: f64,
        y0: &[f64],
        t1: f64,
        y1: &[f64],
        mut passed: Option<&mut Vec<EventFn>>,
    ) -> Crossing {
        let mut worst = Crossing::None;
        let (p0, w0, alpha0) = self.sys.profile.state(t0);
        let (p1, w1, _) = self.sys.profile.state(t1);
        // a prediction errs by far less than a step: a switch predicted beyond two steps even
        // at its earliest is not checked, and when every switch is, none is
        let horizon = 2.0 * (t1 - t0);
        let skip_all = self.near_min - t0 > horizon;
        let mut near_min = f64::INFINITY;
        let n_scan = if skip_all { 0 } else { self.sys.switches.len() };
        for s in 0..n_scan {
            if !self.sys.switches[s].active {
                continue;
            }
            if self.t_near[s] - t0 > horizon {
                near_min = near_min.min(self.t_near[s]);
                continue;
            }
            let (a0, r0) = self.switch_angle_at(s, t0, p0, w0, y0);
            let sign = r0.signum();
            let (dist, target) = self.next_boundary(s, a0, sign);
            // the expected time of this switch at the present rate, with a margin of 5% for the
            // vibration on top of it and twice what the nominal acceleration gains over the
            // horizon (a run-up reaches the boundary by |a| dt^2 / 2r earlier): steps well
            // short of it skip the switch
            let dt_lin = if r0 == 0.0 { 0.0 } else { dist / r0.abs() };
            let gain =
                if r0 == 0.0 { 0.0 } else { (self.sys.switches[s].kappa_coef * alpha0).abs() * dt_lin / r0.abs() };
            self.t_near[s] = t0 + (1.0 - 0.05 - gain) * dt_lin;
            near_min = near_min.min(self.t_near[s]);
            if self.t_near[s] - t0 > horizon {
                continue; // as far as a cached prediction that would have been skipped
            }
            let (a1, _) = self.switch_angle_at(s, t1, p1, w1, y1);
            let travel = (a1 - a0) * sign;
            let tol = ANGLE_TOL.max(r0.abs() * EVENT_GROUP_TIME);
            let (c, ev) = if travel > dist + tol {
                (Crossing::Passed, Some(EventFn::Angle { s, target, sign }))
            } else if travel >= dist - tol {
                (Crossing::Landed, None)
            } else {
                // backwards past the previous boundary (the angle rate reversed)
                let (back, target_b) = self.next_boundary(s, a0, -sign);
                if -travel > back + tol {
                    (Crossing::Passed, Some(EventFn::Angle { s, target: target_b, sign: -sign }))
                } else {
                    (Crossing::None, None)
                }
            };
            worst = worse(worst, c);
            match (&mut passed, ev) {
                (Some(list), Some(ev)) => list.push(ev),
                (None, _) if worst == Crossing::Passed => {
                    // the scan stops short: the least prediction is not known
                    self.near_min = f64::NEG_INFINITY;
                    return worst;
                }
                _ => {}
            }
        }
        if !skip_all {
            self.near_min = near_min;
        }
        for e in 0..self.sys.elements.len() {
            let b = self.sys.elements[e].half_backlash;
            if b <= 0.0 {
                continue;
            }
            let (d1, v1) = self.gap(e, t1, y1);
            let tol = GAP_TOL.max(v1.abs() * EVENT_GROUP_TIME);
            // (distance past the boundary, the boundary, direction of the crossing)
            let candidates: [(f64, f64, f64); 2] = match self.modes.contact[e] {
                1 => [(b - d1, b, -1.0), (f64::NEG_INFINITY, 0.0, 0.0)],
                -1 => [(d1 + b, -b, 1.0), (f64::NEG_INFINITY, 0.0, 0.0)],
                _ => [(d1 - b, b, 1.0), (-b - d1, -b, -1.0)],
            };
            for (over, target, sign) in candidates {
                let c = classify(over, tol);
                worst = worse(worst, c);
                match &mut passed {
                    Some(list) if c == Crossing::Passed => list.push(EventFn::Gap { e, target, sign }),
                    None if worst == Crossing::Passed => return worst,
                    _ => {}
                }
            }
        }
        worst
    }

    /// The state entries an event function reads (its value depends on no other).
    #[must_use]
    pub fn event_states(&self, ev: &EventFn) -> Vec<usize> {
        let nf = self.sys.n_free;
        let row = match *ev {
            EventFn::Angle { s, .. } => &self.sys.switches[s].coef,
            EventFn::Gap { e, .. } => &self.sys.elements[e].row,
        };
        row.iter().filter(|&&(j, _)| j < nf).map(|&(j, _)| j).collect()
    }

    /// The event function as a linear form in the state, when it is one: an angle switch
    /// whose coordinates are all free DOFs. (Backlash gaps and switches on driven DOFs are not.)
    #[must_use]
    pub fn linear_event(&self, ev: &EventFn) -> Option<LinearEvent> {
        let nf = self.sys.n_free;
        match *ev {
            EventFn::Angle { s, target, sign } => {
                let sw = &self.sys.switches[s];
                if sw.coef.iter().any(|&(j, _)| j >= nf) {
                    return None;
                }
                Some(LinearEvent {
                    weights: sw.coef.clone(),
                    kappa_coef: sw.kappa_coef,
                    offset: sw.offset,
                    target,
                    sign,
                })
            }
            EventFn::Gap { .. } => None,
        }
    }

    /// Value of an event function (< 0 before the event) at (t, y).
    pub fn event_value(&mut self, ev: &EventFn, t: f64, y: &[f64]) -> f64 {
        match *ev {
            EventFn::Angle { s, target, sign } => (self.switch_angle(s, t, y).0 - target) * sign,
            EventFn::Gap { e, target, sign } => (self.gap(e, t, y).0 - target) * sign,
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

/// An event function located by the root finder.
#[derive(Debug, Clone, Copy)]
pub enum EventFn {
    Angle { s: usize, target: f64, sign: f64 },
    Gap { e: usize, target: f64, sign: f64 },
}

/// An event function linear in the state, `sign (kappa_coef phi(t) + offset + sum_j w_j y_j -
/// target)`: the same value as [`Dynamics::event_value`], from `sum_j w_j y_j` (which a stepper
/// can interpolate as one scalar).
#[derive(Debug, Clone)]
pub struct LinearEvent {
    /// (state index, weight)
    pub weights: Vec<(usize, f64)>,
    kappa_coef: f64,
    offset: f64,
    target: f64,
    sign: f64,
}

impl LinearEvent {
    /// The event function at `t` where the state's combination `sum_j w_j y_j` is `lin`.
    #[inline]
    #[must_use]
    pub fn value(&self, profile: &crate::profile::SpeedProfile, t: f64, lin: f64) -> f64 {
        ((self.kappa_coef * profile.angle(t) + self.offset + lin) - self.target) * self.sign
    }
}

fn worse(a: Crossing, b: Crossing) -> Crossing {
    match (a, b) {
        (Crossing::Passed, _) | (_, Crossing::Passed) => Crossing::Passed,
        (Crossing::Landed, _) | (_, Crossing::Landed) => Crossing::Landed,
        _ => Crossing::None,
    }
}

/// `over` > 0 means past the boundary by that much.
fn classify(over: f64, tol: f64) -> Crossing {
    if over > tol {
        Crossing::Passed
    } else if over >= -tol {
        Crossing::Landed
    } else {
        Crossing::None
    }
}

/// `x` reduced to [0, 2 pi): a floor instead of libm's fmod, which costs hundreds of
/// instructions for arguments of thousands of radians; the rounding is far below the angle's own.
#[inline]
fn reduce(x: f64) -> f64 {
    let r = x - TWO_PI * (x * (1.0 / TWO_PI)).floor();
    if r < 0.0 {
        0.0
    } else if r >= TWO_PI {
        r - TWO_PI
    } else {
        r
    }
}
