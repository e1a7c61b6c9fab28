//! Events: the switch angles and backlash gaps whose boundaries change the modes, setting the
//! modes from a state, and classifying a trial step ([`Crossing`]) with the event functions it
//! passed ([`EventFn`], [`LinearEvent`]) for the root finder.

use super::{Dynamics, ANGLE_TOL, EVENT_GROUP_TIME, GAP_TOL, TWO_PI};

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

/// A fingerprint of a state's bits (to know a state met before again).
fn state_key(y: &[f64]) -> u64 {
    y.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, v| (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3))
}

/// A switch by its earliest time, ordered so that `BinaryHeap` pops the least first.
#[derive(Debug, Clone, Copy)]
pub(super) struct Earliest(f64, usize);

impl PartialEq for Earliest {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == std::cmp::Ordering::Equal
    }
}
impl Eq for Earliest {}
impl PartialOrd for Earliest {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Earliest {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// The switch angles, rates and next boundaries computed at one state (time and fingerprint),
/// each entry NaN until asked for: the scan of a step's end, the mode setting there and the
/// scan of the next step's start read the same state, and compute each once.
#[derive(Debug, Clone)]
pub(super) struct AngleSlot {
    t: u64,
    key: u64,
    /// per switch: angle, rate, distance to the next boundary along the rate's sign, that
    /// boundary's unreduced angle
    at: Vec<[f64; 4]>,
}

impl AngleSlot {
    pub(super) fn new(n_switches: usize) -> Self {
        AngleSlot { t: f64::NAN.to_bits(), key: 0, at: vec![[f64::NAN; 4]; n_switches] }
    }
}

impl Dynamics<'_> {
    /// Drop every switch-time prediction (the nominal acceleration jumped: a profile breakpoint).
    pub fn forget_predictions(&mut self) {
        self.t_near.iter_mut().for_each(|x| *x = f64::NAN);
        self.near_min = f64::NEG_INFINITY;
    }

    /// The slot of [`AngleSlot`]s holding the state `(t, y)` with fingerprint `key`; the other
    /// slot is emptied for it when neither does.
    fn angle_slot(&mut self, t: f64, key: u64) -> usize {
        let tb = t.to_bits();
        let i = match self.angles.iter().position(|a| a.t == tb && a.key == key) {
            Some(i) => i,
            None => {
                let i = 1 - self.angles_last;
                let a = &mut self.angles[i];
                a.t = tb;
                a.key = key;
                a.at.iter_mut().for_each(|v| *v = [f64::NAN; 4]);
                i
            }
        };
        self.angles_last = i;
        i
    }

    /// [`Self::switch_angle_at`] through the slot of its state.
    #[inline]
    fn angle_in(&mut self, slot: usize, s: usize, t: f64, phi: f64, w: f64, y: &[f64]) -> (f64, f64) {
        let v = self.angles[slot].at[s];
        if !v[0].is_nan() {
            return (v[0], v[1]);
        }
        let (a, r) = self.switch_angle_at(s, t, phi, w, y);
        let v = &mut self.angles[slot].at[s];
        v[0] = a;
        v[1] = r;
        (a, r)
    }

    /// [`Self::next_boundary`] along the rate's sign, through the slot of the state whose
    /// angle and rate (from [`Self::angle_in`]) are `a`, `r`.
    #[inline]
    fn boundary_in(&mut self, slot: usize, s: usize, a: f64, r: f64) -> (f64, f64) {
        let v = self.angles[slot].at[s];
        if !v[2].is_nan() {
            return (v[2], v[3]);
        }
        let (dist, target) = self.next_boundary(s, a, r.signum());
        let v = &mut self.angles[slot].at[s];
        v[2] = dist;
        v[3] = target;
        (dist, target)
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
        let mut contact_changed = false;
        let mut switched = std::mem::take(&mut self.changed_switches);
        switched.clear();
        // the next switch time at the present rates, as [`Self::next_switch_time`] computes it
        // from the same angles (asked for next, at the same state)
        let mut next = f64::INFINITY;
        let (phi, w, _) = self.sys.profile.state(t);
        let key = state_key(y);
        let slot = self.angle_slot(t, key);
        // the least earliest time of the switches passed over below
        let mut skipped = f64::INFINITY;
        for s in 0..self.sys.switches.len() {
            if !self.sys.switches[s].active {
                continue;
            }
            if self.t_near[s] > t {
                // short of its next boundary until its earliest time (`t_near`, the bound below
                // its crossing that the scan trusts): its segment stands
                skipped = skipped.min(self.t_near[s]);
                continue;
            }
            let (a, r) = self.angle_in(slot, s, t, phi, w, y);
            // a switch whose earliest time is past the least prediction so far cannot be the next
            if r != 0.0 && !(self.t_near[s] >= next) {
                next = next.min(t + self.boundary_in(slot, s, a, r).0 / r.abs());
            }
            let nudge = r.signum() * ANGLE_TOL.max(r.abs() * EVENT_GROUP_TIME);
            let x = reduce(a + nudge);
            let seg = self.sys.switches[s].segment_of(x) as u16;
            if seg != self.modes.seg[s] {
                changed = true;
                switched.push(s);
                // a switch's prediction is of its angle, which a mode change elsewhere does not
                // move by more than the margin: only this one is stale
                self.t_near[s] = f64::NAN;
                self.near_min = f64::NEG_INFINITY;
            }
            self.modes.seg[s] = seg;
        }
        if skipped < next {
            // one passed over may still be the next
            let mut cand = std::mem::take(&mut self.candidates);
            cand.clear();
            for s in 0..self.sys.switches.len() {
                if self.sys.switches[s].active && self.t_near[s] > t && self.t_near[s] < next {
                    cand.push(Earliest(self.t_near[s], s));
                }
            }
            next = self.earliest_prediction(slot, t, phi, w, y, &mut cand, next);
            self.candidates = cand;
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
                contact_changed |= c != self.modes.contact[e];
                self.modes.contact[e] = c;
            }
        }
        if contact_changed {
            self.refresh_stiffness();
        } else if changed {
            // only the laws that read a switch that changed
            self.refresh_after_switches(&switched);
        }
        changed |= contact_changed;
        self.changed_switches = switched;
        self.refresh_smooth(t, y);
        self.next_switch = (t, key, next);
        changed
    }

    /// The earliest time switch `s` may reach its next boundary, as the last scan bounded it
    /// (NaN: not known).
    #[must_use]
    pub fn earliest(&self, s: usize) -> f64 {
        self.t_near[s]
    }

    /// When the next switch boundary is reached at the present rates (`t + distance / rate`,
    /// the least over the active switches; infinite without one): a stepper whose steps are not
    /// bounded by the modes' frequencies ends a step just past it, so that the step passes one
    /// boundary and the root finder has one function to search.
    #[must_use]
    pub fn next_switch_time(&mut self, t: f64, y: &[f64]) -> f64 {
        let (t_set, key_set, next) = self.next_switch;
        let key = state_key(y);
        if t_set.to_bits() == t.to_bits() && key_set == key {
            // set_modes at this state found it already
            return next;
        }
        let (phi, w, _) = self.sys.profile.state(t);
        let slot = self.angle_slot(t, key);
        let mut best = f64::INFINITY;
        // a switch short of its boundary until `t_near` is searched only if that is before the
        // least prediction found (as in `set_modes`)
        let mut cand = std::mem::take(&mut self.candidates);
        cand.clear();
        for s in 0..self.sys.switches.len() {
            if !self.sys.switches[s].active {
                continue;
            }
            if self.t_near[s] > t {
                cand.push(Earliest(self.t_near[s], s));
                continue;
            }
            let (a, r) = self.angle_in(slot, s, t, phi, w, y);
            if r == 0.0 {
                continue;
            }
            let (dist, _) = self.boundary_in(slot, s, a, r);
            best = best.min(t + dist / r.abs());
        }
        best = self.earliest_prediction(slot, t, phi, w, y, &mut cand, best);
        self.candidates = cand;
        best
    }

    /// The least of `next` and the predicted boundary times (at the present rates) of the
    /// switches `cand` (each with its earliest time `t_near`), searched earliest first until the
    /// earliest left is not before the least found: a switch cannot reach its boundary before
    /// its earliest time, so those left cannot be the next. Empties `cand` only as far as it
    /// searched.
    #[allow(clippy::too_many_arguments)]
    fn earliest_prediction(
        &mut self,
        slot: usize,
        t: f64,
        phi: f64,
        w: f64,
        y: &[f64],
        cand: &mut Vec<Earliest>,
        mut next: f64,
    ) -> f64 {
        // a min-heap on the earliest times (built in linear time; few are popped)
        let mut heap = std::collections::BinaryHeap::from(std::mem::take(cand));
        while let Some(&Earliest(tn, s)) = heap.peek() {
            if tn >= next {
                break;
            }
            heap.pop();
            let (a, r) = self.angle_in(slot, s, t, phi, w, y);
            if r != 0.0 {
                next = next.min(t + self.boundary_in(slot, s, a, r).0 / r.abs());
            }
        }
        *cand = heap.into_vec();
        next
    }

    /// Distance (along the motion) from a switch angle to its next boundary, and that boundary's
    /// unreduced angle.
    fn next_boundary(&self, s: usize, a: f64, r: f64) -> (f64, f64) {
        let sw = &self.sys.switches[s];
        let x = reduce(a);
        let nudge = ANGLE_TOL.max(r.abs() * EVENT_GROUP_TIME);
        // ahead along the motion in [0, 2 pi); a boundary just passed (within the nudge, also
        // across the wrap at 0 = 2 pi) is a turn away (selects, not branches: the sides are
        // unpredictable)
        let fwd = r >= 0.0;
        let mut best = f64::INFINITY;
        for &b in &sw.breakpoints {
            let d = if fwd { b - x } else { x - b };
            let d = if d < 0.0 { d + TWO_PI } else { d };
            let d = if d <= nudge { d + TWO_PI } else { d };
            best = if d < best { d } else { best };
        }
        (best, if fwd { a + best } else { a - best })
    }

    /// Classify where the event functions stand at the end of a trial step from (t0, y0) to
    /// (t1, y1) with the modes held; returns the worst case.
    /// The functions it passed are kept for [`Self::last_passed`] (the root finder's list:
    /// one scan serves both).
    pub fn check_step(&mut self, t0: f64, y0: &[f64], t1: f64, y1: &[f64]) -> Crossing {
        let mut passed = std::mem::take(&mut self.passed);
        passed.clear();
        let c = self.scan_step(t0, y0, t1, y1, Some(&mut passed));
        self.passed = passed;
        c
    }

    /// The event functions the last [`Self::check_step`] passed beyond tolerance, each with the
    /// boundary it passed (what [`Self::passed_events`] gives for the same step).
    #[must_use]
    pub fn last_passed(&self) -> &[EventFn] {
        &self.passed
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
        // the slots of the step's two states, found at the first switch that reads them
        let mut slots: Option<(usize, usize)> = None;
        for s in 0..n_scan {
            if !self.sys.switches[s].active {
                continue;
            }
            if self.t_near[s] - t0 > horizon {
                near_min = near_min.min(self.t_near[s]);
                continue;
            }
            let (slot0, slot1) = *slots.get_or_insert_with(|| {
                let k0 = state_key(y0);
                let k1 = state_key(y1);
                let s0 = self.angle_slot(t0, k0);
                (s0, self.angle_slot(t1, k1))
            });
            let (a0, r0) = self.angle_in(slot0, s, t0, p0, w0, y0);
            let sign = r0.signum();
            let (dist, target) = self.boundary_in(slot0, s, a0, r0);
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
            let (a1, _) = self.angle_in(slot1, s, t1, p1, w1, y1);
            let travel = (a1 - a0) * sign;
            let tol = ANGLE_TOL.max(r0.abs() * EVENT_GROUP_TIME);
            let (c, ev) = if travel > dist + tol {
                (Crossing::Passed, Some(EventFn::Angle { s, target, sign }))
            } else if travel >= dist - tol {
                (Crossing::Landed, None)
            } else if travel >= 0.0 {
                // forward, short of the next boundary: no previous one can be passed
                (Crossing::None, None)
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

    /// Value of an event function (< 0 before the event) at (t, y).
    pub fn event_value(&mut self, ev: &EventFn, t: f64, y: &[f64]) -> f64 {
        match *ev {
            EventFn::Angle { s, target, sign } => (self.switch_angle(s, t, y).0 - target) * sign,
            EventFn::Gap { e, target, sign } => (self.gap(e, t, y).0 - target) * sign,
        }
    }
}

impl<'a> Dynamics<'a> {
    /// The event function as a linear form in the state, when it is one: an angle switch
    /// whose coordinates are all free DOFs. (Backlash gaps and switches on driven DOFs are not.)
    /// It borrows the system, not these dynamics.
    #[must_use]
    pub fn linear_event(&self, ev: &EventFn) -> Option<LinearEvent<'a>> {
        let sys: &'a crate::system::System = self.sys;
        let nf = sys.n_free;
        match *ev {
            EventFn::Angle { s, target, sign } => {
                let sw = &sys.switches[s];
                if sw.coef.iter().any(|&(j, _)| j >= nf) {
                    return None;
                }
                Some(LinearEvent { weights: &sw.coef, kappa_coef: sw.kappa_coef, offset: sw.offset, target, sign })
            }
            EventFn::Gap { .. } => None,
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
#[derive(Debug, Clone, Copy)]
pub struct LinearEvent<'a> {
    /// (state index, weight)
    pub weights: &'a [(usize, f64)],
    kappa_coef: f64,
    offset: f64,
    target: f64,
    sign: f64,
}

impl LinearEvent<'_> {
    /// The event function at `t` where the state's combination `sum_j w_j y_j` is `lin`.
    #[inline]
    #[must_use]
    pub fn value(&self, profile: &crate::profile::SpeedProfile, t: f64, lin: f64) -> f64 {
        self.value_at(profile.angle(t), lin)
    }

    /// [`Self::value`] where the nominal angle is `phi` (one profile lookup for every function
    /// evaluated at the same time).
    #[inline]
    #[must_use]
    pub fn value_at(&self, phi: f64, lin: f64) -> f64 {
        ((self.kappa_coef * phi + self.offset + lin) - self.target) * self.sign
    }

    /// Its rate where the nominal speed is `w` and the rate of `sum_j w_j y_j` is `lin_rate`.
    #[inline]
    #[must_use]
    pub fn rate_at(&self, w: f64, lin_rate: f64) -> f64 {
        (self.kappa_coef * w + lin_rate) * self.sign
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

/// `x.floor()` without the library call that baseline x86-64 makes of it (no `roundsd`
/// before SSE4.1): truncation, one lower for a negative fraction, which is exact below 2^52.
#[inline(always)]
pub(crate) fn floor(x: f64) -> f64 {
    if x.abs() < 4.0e15 {
        #[allow(clippy::cast_possible_truncation, clippy::cast_precision_loss)]
        let t = x as i64 as f64;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x.floor()
    }
}

/// `x` reduced to [0, 2 pi): a floor instead of libm's fmod, which costs hundreds of
/// instructions for arguments of thousands of radians; the rounding is far below the angle's own.
#[inline]
pub(super) fn reduce(x: f64) -> f64 {
    let r = x - TWO_PI * floor(x * (1.0 / TWO_PI));
    if r < 0.0 {
        0.0
    } else if r >= TWO_PI {
        r - TWO_PI
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_fast_floor_is_the_library_floor() {
        let mut xs = vec![0.0, -0.5, 0.5, -1.0, 1.0, -1e-300, 1e-300, 2.5, -2.5, 4.0e15, -4.0e15, 1e20, -1e20];
        for k in -2000..2000 {
            let x = f64::from(k);
            xs.extend([x, x + 0.5, x - f64::EPSILON * x.abs(), x + f64::EPSILON * x.abs(), x * 1234.5678]);
        }
        for x in xs {
            assert_eq!(super::floor(x), x.floor(), "{x}");
        }
    }
}
