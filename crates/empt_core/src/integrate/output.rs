//! What a run records: the channel table of a model (every name it can record, the default set
//! first), the [`Recorder`] that samples it on the output grid, and the [`SimOutput`].

use crate::dynamics::Dynamics;
use crate::error::IntegrationError;
use crate::signal::park::{dq_to_abc_at, dq_to_abc_track, SinCosTrack};
use crate::system::{ElementKind, MachineDrive, System};
use std::f64::consts::PI;

/// Counters of a run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Stats {
    pub steps: u64,
    pub rejected: u64,
    pub events: u64,
    pub located: u64,
    pub rhs: u64,
    pub factorizations: u64,
    pub jacobians: u64,
    /// steps of the exponential method taken by DOPRI5: the next event was closer than a small
    /// fraction of every mode's time scale
    pub short_steps: u64,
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

impl Ch {
    /// Columns of the channel.
    fn width(self) -> usize {
        match self {
            Ch::Iabc(_) => 3,
            Ch::Vdq(_) => 2,
            _ => 1,
        }
    }

    /// SI unit of the channel (a mesh force is a line-of-action force; a coupling's "force"
    /// is its torque).
    fn unit(self, sys: &System) -> &'static str {
        match self {
            Ch::Theta(_) | Ch::Encoder(_) | Ch::Twist(_) => "rad",
            Ch::Speed(_) => "rad/s",
            Ch::Accel(_) => "rad/s2",
            Ch::Iq(m) if matches!(sys.machines[m].drive, MachineDrive::Engine { .. }) => "1",
            Ch::Id(_) | Ch::Iq(_) | Ch::Iabc(_) => "A",
            Ch::Vdq(_) | Ch::Vd(_) | Ch::Vq(_) => "V",
            Ch::Torque(_) | Ch::CouplingTorque(_) => "N.m",
            Ch::Force(_) => "N",
            Ch::Dte(_) => "m",
            Ch::Stiffness(_) => "N/m",
            Ch::Contact(_) => "1",
        }
    }
}

/// Every channel a model can record, default set first: `(name, columns, SI unit, in the
/// default set)`.
#[must_use]
pub fn channel_info(sys: &System) -> Vec<(String, usize, &'static str, bool)> {
    let t = channel_table(sys);
    let row = |c: &(String, Ch, bool)| (c.0.clone(), c.1.width(), c.1.unit(sys), c.2);
    let mut out: Vec<_> = t.iter().filter(|c| c.2).map(row).collect();
    out.extend(t.iter().filter(|c| !c.2).map(row));
    out
}

/// Every channel name a model can record, default set first.
#[must_use]
pub fn available_channels(sys: &System) -> Vec<String> {
    let t = channel_table(sys);
    let mut out: Vec<String> = t.iter().filter(|c| c.2).map(|c| c.0.clone()).collect();
    out.extend(t.iter().filter(|c| !c.2).map(|c| c.0.clone()));
    out
}

/// Samples the requested channels at output times (the state there from the dense output).
pub(super) struct Recorder<'s> {
    chans: Vec<(Ch, usize)>,
    pub(super) out: Vec<Channel>,
    need_accel: bool,
    sys: &'s System,
    ydot: Vec<f64>,
    /// per channel, the sine and cosine of the electrical angle followed from sample to sample
    /// (phase currents of a PMSM: an exact `sin_cos` every few samples, Taylor steps between)
    tracks: Vec<SinCosTrack>,
    /// the channels as direct reads of the state, when every one is of a kind that has one
    /// (the common recording of phase currents, encoder and speeds): no dispatch per sample
    fast: Option<Vec<Fast>>,
    /// the nominal angle and speed at each sample of a [`Self::record_rows`] call
    nominal: Vec<(f64, f64)>,
}

/// A channel read straight from the state (a free DOF, a PMSM's fluxes), as
/// [`Recorder::record`] computes it in general: the same operations, so the same values.
#[derive(Debug, Clone, Copy)]
enum Fast {
    /// `kappa phi + q` (`scale` 1) or the encoder's count of it (`scale` the counts per radian)
    Angle {
        dof: usize,
        kappa: f64,
        ppr: Option<f64>,
    },
    Speed {
        dof: usize,
        kappa: f64,
    },
    /// a PMSM's currents from its fluxes at `state`, `state + 1`: d, q or the three phases
    /// (at electrical angle `pp (kappa phi + q)`)
    Current {
        which: u8,
        state: usize,
        flux: f64,
        ld: f64,
        lq: f64,
        dof: usize,
        kappa: f64,
        pp: f64,
    },
    /// a plain element (no transmission error, no backlash, its stiffness from the modes, on
    /// free DOFs): force (`which` 0), deflection (1) or stiffness (2)
    Element {
        e: usize,
        which: u8,
    },
    /// the same element's force or deflection as combination `l` of [`Recorder::lin_weights`]:
    /// one combination of the state over a step (its stiffness set by the modes), whose value a
    /// sample carries after the state (`y[n_states + l]`)
    Lin {
        l: usize,
        e: usize,
        which: u8,
    },
}

/// [`dq_to_abc_track`], in a build for AVX2 where the CPU has it (four lanes a vector; Rust
/// does not contract into FMA, so both builds give the same bits).
fn abc_rows<F: Fn(usize) -> (f64, f64, f64)>(track: &mut SinCosTrack, n: usize, dqe: F, out: &mut Vec<f64>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn avx2<F: Fn(usize) -> (f64, f64, f64)>(track: &mut SinCosTrack, n: usize, dqe: F, out: &mut Vec<f64>) {
            dq_to_abc_track(track, n, dqe, out);
        }
        // SAFETY: the CPU has AVX2 (checked just above)
        return unsafe { avx2(track, n, dqe, out) };
    }
    dq_to_abc_track(track, n, dqe, out);
}

impl Fast {
    /// The direct read of channel `ch` (None where it needs more than the state).
    fn of(sys: &System, ch: Ch) -> Option<Fast> {
        let nf = sys.n_free;
        let free = |d: usize| (d < nf).then_some(d);
        match ch {
            Ch::Theta(d) => Some(Fast::Angle { dof: free(d)?, kappa: sys.kappa[d], ppr: None }),
            Ch::Speed(d) => Some(Fast::Speed { dof: free(d)?, kappa: sys.kappa[d] }),
            Ch::Encoder(m) => {
                let mach = &sys.machines[m];
                Some(Fast::Angle {
                    dof: free(mach.dof)?,
                    kappa: sys.kappa[mach.dof],
                    ppr: Some(mach.encoder_ppr as f64),
                })
            }
            Ch::Id(m) | Ch::Iq(m) | Ch::Iabc(m) => {
                let mach = &sys.machines[m];
                if !matches!(mach.drive, MachineDrive::VectorControl { .. } | MachineDrive::Resistive { .. }) {
                    return None;
                }
                let p = &mach.params;
                Some(Fast::Current {
                    which: match ch {
                        Ch::Id(_) => 0,
                        Ch::Iq(_) => 1,
                        _ => 2,
                    },
                    state: mach.state,
                    flux: p.flux,
                    ld: p.ld,
                    lq: p.lq,
                    dof: free(mach.dof)?,
                    kappa: sys.kappa[mach.dof],
                    pp: p.pole_pairs,
                })
            }
            Ch::Force(e) | Ch::CouplingTorque(e) | Ch::Dte(e) | Ch::Twist(e) | Ch::Stiffness(e) => {
                let el = &sys.elements[e];
                let plain = el.te.is_empty()
                    && el.half_backlash == 0.0
                    && !matches!(el.law, crate::system::StiffnessLaw::Smooth { .. })
                    && el.row.iter().all(|&(j, _)| j < nf);
                plain.then_some(Fast::Element {
                    e,
                    which: match ch {
                        Ch::Force(_) | Ch::CouplingTorque(_) => 0,
                        Ch::Dte(_) | Ch::Twist(_) => 1,
                        _ => 2,
                    },
                })
            }
            _ => None,
        }
    }
}

impl<'s> Recorder<'s> {
    pub(super) fn new(sys: &'s System, names: Option<&[String]>, n_out: usize) -> Result<Self, IntegrationError> {
        let table = channel_table(sys);
        let wanted: Vec<String> = match names {
            Some(n) => n.to_vec(),
            None => table.iter().filter(|c| c.2).map(|c| c.0.clone()).collect(),
        };
        let mut chans = vec![];
        let mut out = vec![];
        let mut width_total = 1; // the time column
        for name in &wanted {
            if let Some((_, ch, _)) = table.iter().find(|c| c.0 == *name) {
                width_total += ch.width();
            }
        }
        // the recorded samples, and once more as the arrays handed to the caller (a single
        // sample, a session's probe of its present values, is not worth reading the limits)
        if n_out > 1 {
            crate::resources::check_memory(
                &format!("the output ({n_out} samples x {width_total} columns)"),
                2.0 * crate::resources::f64_bytes(n_out as f64 * width_total as f64),
                "record fewer channels, a shorter run or a lower fs",
            )
            .map_err(IntegrationError::TooLarge)?;
        }
        for name in wanted {
            let Some((_, ch, _)) = table.iter().find(|c| c.0 == name) else {
                let known: Vec<&str> = table.iter().map(|c| c.0.as_str()).collect();
                return Err(IntegrationError::UnknownChannel { name, known: known.join(", ") });
            };
            let width = ch.width();
            chans.push((*ch, width));
            out.push(Channel { name, width, data: Vec::with_capacity(n_out * width) });
        }
        let need_accel = chans.iter().any(|c| matches!(c.0, Ch::Accel(_)));
        let tracks = chans.iter().map(|_| SinCosTrack::new()).collect();
        let mut fast: Option<Vec<Fast>> = chans.iter().map(|&(ch, _)| Fast::of(sys, ch)).collect();
        let mut n_lin = 0;
        for f in fast.iter_mut().flatten() {
            if let Fast::Element { e, which: which @ (0 | 1) } = *f {
                *f = Fast::Lin { l: n_lin, e, which };
                n_lin += 1;
            }
        }
        Ok(Recorder { chans, out, need_accel, sys, ydot: vec![0.0; sys.n_states], tracks, fast, nominal: vec![] })
    }

    /// How many combinations [`Self::lin_weights`] gives.
    pub(super) fn lin_count(&self) -> usize {
        self.fast.iter().flatten().filter(|f| matches!(f, Fast::Lin { .. })).count()
    }

    /// The combinations `sum_j w_j y_j` of the state that channels read over a step with the
    /// modes of `dy` (see [`super::Grid`]), into `out`; a sample's state entries are followed
    /// by their values.
    pub(super) fn lin_weights(&self, dy: &Dynamics, out: &mut Vec<Vec<(usize, f64)>>) {
        let nf = self.sys.n_free;
        let mut l = 0;
        for f in self.fast.iter().flatten() {
            let Fast::Lin { e, which, .. } = *f else { continue };
            if out.len() <= l {
                out.push(vec![]);
            }
            let w = &mut out[l];
            w.clear();
            let el = &self.sys.elements[e];
            if which == 0 {
                // Dynamics::element_force_with of a plain element: k d + c v
                let k = dy.stiffness()[e];
                w.extend(el.row.iter().map(|&(j, c)| (j, k * c)));
                w.extend(el.row.iter().map(|&(j, c)| (nf + j, el.damping * c)));
            } else {
                w.extend(el.row.iter().copied());
            }
            l += 1;
        }
        out.truncate(l);
    }

    /// The state entries read for themselves, not through a combination of
    /// [`Self::lin_weights`] (a subset of [`Self::states_read`]; None with it).
    pub(super) fn direct_states(&self) -> Option<Vec<usize>> {
        let mut all = self.states_read()?;
        let Some(fast) = &self.fast else { return Some(all) };
        let nf = self.sys.n_free;
        let mut own = vec![];
        for f in fast {
            match *f {
                Fast::Lin { .. } => {}
                Fast::Angle { dof, .. } => own.push(dof),
                Fast::Speed { dof, .. } => own.push(nf + dof),
                Fast::Current { which, state, dof, .. } => {
                    own.extend([state, state + 1]);
                    if which == 2 {
                        own.push(dof);
                    }
                }
                Fast::Element { e, .. } => {
                    let el = &self.sys.elements[e];
                    own.extend(el.row.iter().flat_map(|&(j, _)| [j, nf + j]));
                }
            }
        }
        all.retain(|i| own.contains(i));
        Some(all)
    }

    /// The state entries the recorded channels read, sorted (None: every one, for an
    /// acceleration needs the whole right-hand side). A stepper can interpolate only these at
    /// the output samples.
    pub(super) fn states_read(&self) -> Option<Vec<usize>> {
        let sys = self.sys;
        let nf = sys.n_free;
        let mut idx = vec![];
        let dof = |d: usize, idx: &mut Vec<usize>| {
            if d < nf {
                idx.extend([d, nf + d]);
            }
        };
        let q = |d: usize, idx: &mut Vec<usize>| {
            if d < nf {
                idx.push(d);
            }
        };
        for &(ch, _) in &self.chans {
            match ch {
                Ch::Accel(_) => return None,
                Ch::Theta(d) => q(d, &mut idx),
                Ch::Speed(d) => {
                    if d < nf {
                        idx.push(nf + d);
                    }
                }
                Ch::Id(m) | Ch::Iq(m) | Ch::Iabc(m) | Ch::Torque(m) | Ch::Encoder(m)
                    if !matches!(sys.machines[m].drive, MachineDrive::Engine { .. }) =>
                {
                    // the currents (and the torque) from the fluxes, the phases from the angle
                    let mach = &sys.machines[m];
                    q(mach.dof, &mut idx);
                    if !matches!(ch, Ch::Encoder(_)) && !matches!(mach.drive, MachineDrive::TorqueSource { .. }) {
                        idx.extend([mach.state, mach.state + 1]);
                    }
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
                    dof(mach.dof, &mut idx);
                    idx.extend(mach.state..mach.state + mach.n_states());
                }
                Ch::Force(e)
                | Ch::Dte(e)
                | Ch::Stiffness(e)
                | Ch::Contact(e)
                | Ch::Twist(e)
                | Ch::CouplingTorque(e) => {
                    let el = &sys.elements[e];
                    for &(d, _) in &el.row {
                        dof(d, &mut idx);
                    }
                    if let crate::system::StiffnessLaw::Smooth { switch, faults, .. } = &el.law {
                        let switches = std::iter::once(*switch).chain(faults.iter().map(|f| f.switch));
                        for s in switches {
                            for &(d, _) in &sys.switches[s].coef {
                                dof(d, &mut idx);
                            }
                        }
                    }
                }
            }
        }
        idx.sort_unstable();
        idx.dedup();
        Some(idx)
    }

    /// The entries of a sample (`ys`: the state, then the combinations of
    /// [`Self::lin_weights`]) that the channels read, sorted, when every channel is a direct read
    /// ([`Fast`]): the layout of a row of [`Self::record_rows`]. None otherwise.
    pub(super) fn row_entries(&self) -> Option<Vec<usize>> {
        self.fast.as_ref()?;
        // the direct reads (sorted, below the state's length), then the combinations
        let n = self.sys.n_states;
        let mut v = self.direct_states()?;
        v.extend(n..n + self.lin_count());
        if v.is_empty() {
            // (channels that read no state, a stiffness: a row of one entry counts the samples)
            v.push(0);
        }
        Some(v)
    }

    /// The samples at `times` of one step with the modes of `dy`, every channel a direct read
    /// ([`Fast`]): `rows` holds a row per sample, entry `c` of a row the sample's entry
    /// `entries[c]` ([`Self::row_entries`]). Channel by channel, each a loop over the samples
    /// with its dispatch and its columns looked up once.
    ///
    /// # Panics
    /// If a channel is not a direct read or `rows` is not a row of `entries` per time.
    pub(super) fn record_rows(
        &mut self,
        dy: &Dynamics,
        times: impl Iterator<Item = f64>,
        rows: &[f64],
        entries: &[usize],
    ) {
        let w = entries.len();
        let col = |i: usize| entries.binary_search(&i).expect("an entry the channels read");
        let fast = self.fast.as_ref().expect("direct reads");
        let nf = self.sys.n_free;
        // the nominal angle and speed at each sample, once for every channel
        let nominal = &mut self.nominal;
        nominal.clear();
        nominal.extend(times.map(|t| {
            let (phi, w, _) = self.sys.profile.state(t);
            (phi, w)
        }));
        assert!(rows.len() == nominal.len() * w, "a row per sample");
        let rows_all = rows;
        for ((f, ch), track) in fast.iter().zip(self.out.iter_mut()).zip(self.tracks.iter_mut()) {
            let data = &mut ch.data;
            let rows = rows.chunks_exact(w).zip(nominal.iter());
            match *f {
                Fast::Angle { dof, kappa, ppr } => {
                    let c = col(dof);
                    match ppr {
                        None => data.extend(rows.map(|(r, &(phi, _))| kappa * phi + r[c])),
                        Some(ppr) => data.extend(rows.map(|(r, &(phi, _))| {
                            let theta = kappa * phi + r[c];
                            crate::dynamics::floor(theta * ppr / (2.0 * PI)) * 2.0 * PI / ppr
                        })),
                    }
                }
                Fast::Speed { dof, kappa } => {
                    let c = col(nf + dof);
                    data.extend(rows.map(|(r, &(_, w))| kappa * w + r[c]));
                }
                Fast::Current { which, state, flux, ld, lq, dof, kappa, pp } => {
                    // PmsmParams::currents
                    let (cd, cq) = (col(state), col(state + 1));
                    match which {
                        0 => data.extend(rows.map(|(r, _)| (r[cd] - flux) / ld)),
                        1 => data.extend(rows.map(|(r, _)| r[cq] / lq)),
                        _ => {
                            let ca = col(dof);
                            let dqe = |k: usize| {
                                let r = &rows_all[k * w..(k + 1) * w];
                                let theta = kappa * nominal[k].0 + r[ca];
                                ((r[cd] - flux) / ld, r[cq] / lq, pp * theta)
                            };
                            abc_rows(track, nominal.len(), dqe, data);
                        }
                    }
                }
                Fast::Lin { l, .. } => {
                    let c = col(self.sys.n_states + l);
                    data.extend(rows.map(|(r, _)| r[c]));
                }
                Fast::Element { e, which } => {
                    // Dynamics::deflection_in and element_force_with of a plain element
                    let el = &self.sys.elements[e];
                    let k = dy.stiffness()[e];
                    let cols: Vec<(usize, usize, f64)> =
                        el.row.iter().map(|&(j, c)| (col(j), col(nf + j), c)).collect();
                    data.extend(rows.map(|(r, _)| {
                        let (mut d, mut v) = (0.0, 0.0);
                        for &(cj, cv, c) in &cols {
                            d += c * r[cj];
                            v += c * r[cv];
                        }
                        match which {
                            0 => k * d + el.damping * v,
                            1 => d,
                            _ => k,
                        }
                    }));
                }
            }
        }
    }

    /// Record the sample at `t` of the state `y` (and, after it, the combinations of
    /// [`Self::lin_weights`] where a sample carries them), with the modes of `dy`.
    pub(super) fn record(&mut self, dy: &mut Dynamics, t: f64, y: &[f64]) {
        if self.fast.is_some() {
            // one row of Self::record_rows: the entries read, a combination from the state
            // where `y` does not carry it
            let entries = self.row_entries().expect("direct reads");
            let mut lin = vec![];
            self.lin_weights(dy, &mut lin);
            let n = self.sys.n_states;
            let row: Vec<f64> = entries
                .iter()
                .map(|&i| if i < y.len() { y[i] } else { super::combination(&lin[i - n], y, 0) })
                .collect();
            return self.record_rows(dy, std::iter::once(t), &row, &entries);
        }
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
                    // the currents of a PMSM from its fluxes (the whole machine evaluation, with
                    // its controller, only for the voltages, the torque and an engine)
                    let pmsm =
                        matches!(mach.drive, MachineDrive::VectorControl { .. } | MachineDrive::Resistive { .. });
                    if pmsm && matches!(ch, Ch::Id(_) | Ch::Iq(_) | Ch::Iabc(_)) {
                        let (i_d, i_q) = mach.params.currents(y[mach.state], y[mach.state + 1]);
                        match ch {
                            Ch::Id(_) => data.push(i_d),
                            Ch::Iq(_) => data.push(i_q),
                            _ => data.extend_from_slice(&dq_to_abc_at(
                                i_d,
                                i_q,
                                self.tracks[ci].at(mach.params.pole_pairs * theta),
                            )),
                        }
                        continue;
                    }
                    if let Ch::Encoder(_) = ch {
                        let ppr = mach.encoder_ppr as f64;
                        data.push(crate::dynamics::floor(theta * ppr / (2.0 * PI)) * 2.0 * PI / ppr);
                        continue;
                    }
                    let ev = dy.machine(m, t, y, sys.kappa[mach.dof] * w + u);
                    match ch {
                        Ch::Id(_) => data.push(ev.i_d),
                        Ch::Iq(_) => data.push(ev.i_q),
                        Ch::Iabc(_) => data.extend_from_slice(&dq_to_abc_at(
                            ev.i_d,
                            ev.i_q,
                            self.tracks[ci].at(mach.params.pole_pairs * theta),
                        )),
                        Ch::Vdq(_) => data.extend_from_slice(&[ev.v_d, ev.v_q]),
                        Ch::Vd(_) => data.push(ev.v_d),
                        Ch::Vq(_) => data.push(ev.v_q),
                        Ch::Torque(_) => data.push(ev.torque),
                        _ => {
                            let ppr = mach.encoder_ppr as f64;
                            data.push(crate::dynamics::floor(theta * ppr / (2.0 * PI)) * 2.0 * PI / ppr);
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
                    // a smooth law at this state; the others from the modes
                    let (phi, w, _) = dy.sys.profile.state(t);
                    let k = dy.smooth_stiffness(e, t, phi, w, y).unwrap_or(dy.stiffness()[e]);
                    data.push(match ch {
                        Ch::Force(_) | Ch::CouplingTorque(_) => dy.element_force_with(e, k, d, v),
                        Ch::Dte(_) | Ch::Twist(_) => d,
                        Ch::Stiffness(_) => k,
                        _ => dy.modes.contact[e] as f64,
                    });
                }
            }
        }
    }
}
