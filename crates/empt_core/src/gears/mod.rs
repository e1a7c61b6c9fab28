//! Mesh stiffness from gear geometry by the potential-energy method, external and internal
//! (annulus) spur teeth (docs/gears.md).
//!
//! A tooth pair in contact at `s` along the line of action has the compliance
//! `1/k = 1/k_h + sum_{i=1,2} (1/k_b,i + 1/k_s,i + 1/k_a,i + 1/k_f,i)`: Hertzian contact,
//! bending, shear, axial compression and fillet-foundation deflection ([`energy`]; Yang & Lin
//! 1987, Tian 2004, Sainsot et al. 2004, Chaari et al. 2009); the mesh stiffness is the sum
//! over the pairs in contact. Internal teeth use the annulus's own involute (its space is an
//! external tooth), root outside and tip inside (Chen & Shao 2013; Liang et al. 2016).
//! [`fault`] changes the damaged tooth ([`crate::spec::ToothDamage`]); [`table`] makes the
//! smooth tables the integrator interpolates.

pub mod energy;
pub mod fault;
pub mod geometry;
pub mod table;

pub use geometry::{involute, Gear, Pair};
pub use table::{Piecewise, Spline};

use crate::spec::ToothDamage;
use energy::{Section, ToothLoad};
use std::f64::consts::PI;

/// Sections per tooth for the beam integrals (trapezoid rule; the integrals converge as
/// `n^-2`, below 1e-5 relative at this count).
const SECTIONS: usize = 400;

/// The compliances (m/N) of one pair at one contact position.
#[derive(Debug, Clone, Copy, Default)]
pub struct Compliance {
    pub hertz: f64,
    /// [first gear, second gear]
    pub bending: [f64; 2],
    pub shear: [f64; 2],
    pub axial: [f64; 2],
    pub foundation: [f64; 2],
}

impl Compliance {
    #[must_use]
    pub fn total(&self) -> f64 {
        self.hertz + (0..2).map(|i| self.bending[i] + self.shear[i] + self.axial[i] + self.foundation[i]).sum::<f64>()
    }
}

/// A damage on one gear of a pair: (0 = first, 1 = second, the damage).
pub type Damage<'a> = Option<(usize, &'a ToothDamage)>;

/// One tooth loaded at radius `r_c`: its four compliances and the contact-line width it
/// allows.
fn tooth(pair: &Pair, gi: usize, r_c: f64, damage: Option<&ToothDamage>) -> ([f64; 4], f64) {
    let g = &pair.gears[gi];
    let (e, nu, width) = (pair.young, pair.poisson, pair.width);
    // sections from the root circle to the contact radius
    let radii: Vec<f64> = (0..=SECTIONS).map(|i| g.rf + (r_c - g.rf) * i as f64 / SECTIONS as f64).collect();
    let mut sections: Vec<Section> = radii
        .iter()
        .map(|&r| Section {
            d: g.along(r),
            t: 2.0 * r * g.half_angle(r).sin(),
            b: width,
            lost_area: 0.0,
            lost_inertia: 0.0,
        })
        .collect();
    let (contact_width, foundation_width) = fault::apply(damage, g, width, r_c, &radii, &mut sections);
    let psi = g.half_angle(r_c);
    let a_c = (g.rb / r_c).min(1.0).acos();
    // angle of the force to the normal of the centreline: external a_c - psi, internal
    // a_c + psi (the annulus tooth lies on the other side of its flank)
    let alpha1 = if g.internal { a_c + psi } else { a_c - psi };
    let h_c = r_c * psi.sin();
    let load = ToothLoad { d_c: g.along(r_c), h_c, alpha1 };
    let kb = energy::bending(&sections, &load, e);
    let ks = energy::shear(&sections, &load, e, nu);
    let ka = energy::axial(&sections, &load, e);
    let kf = if pair.foundation {
        let theta_f = g.half_angle(g.rf);
        let s_f = 2.0 * g.rf * theta_f;
        // where the force line meets the centreline, from the root circle
        let meet = r_c * psi.cos() + if g.internal { h_c * alpha1.tan() } else { -h_c * alpha1.tan() };
        let u_f = (meet - g.rf).abs();
        // h_f = r_f / r_int (Sainsot et al. 2004); an annulus rim of the same thickness below
        // the root maps to r_int = 2 r_f - r_rim (an approximation outside the fit's range)
        let h_f = if g.internal { g.rf / (2.0 * g.rf - g.body) } else { g.rf / g.body };
        energy::foundation(e, foundation_width, alpha1, u_f, s_f, h_f, theta_f)
    } else {
        0.0
    };
    ([kb, ks, ka, kf], contact_width)
}

/// The compliances of the pair in contact at `s` (m along the line of action from the start
/// of contact), the damage on one of its teeth.
#[must_use]
pub fn pair_compliance(pair: &Pair, s: f64, damage: Damage) -> Compliance {
    let radii = pair.contact_radii(s);
    let mut c = Compliance::default();
    let mut contact = pair.width;
    for gi in 0..2 {
        let d = damage.and_then(|(g, d)| (g == gi).then_some(d));
        let (t, w) = tooth(pair, gi, radii[gi], d);
        c.bending[gi] = t[0];
        c.shear[gi] = t[1];
        c.axial[gi] = t[2];
        c.foundation[gi] = t[3];
        contact = contact.min(w);
    }
    c.hertz = energy::hertz(pair.young, pair.poisson, contact);
    c
}

/// Stiffness (N/m) of one pair at `s`.
#[must_use]
pub fn pair_stiffness(pair: &Pair, s: f64, damage: Damage) -> f64 {
    1.0 / pair_compliance(pair, s, damage).total()
}

/// A stretch of the output with a fixed number of pairs in contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zone {
    /// pinion (first gear) rotation, rad
    pub start: f64,
    pub end: f64,
    pub pairs: u32,
}

/// Mesh stiffness over `cycles` mesh cycles of the first gear's rotation.
#[derive(Debug, Clone)]
pub struct MeshStiffness {
    /// first-gear rotation (rad), 0 when a pair enters contact (the damaged tooth's pair)
    pub angle: Vec<f64>,
    /// N/m along the line of action
    pub stiffness: Vec<f64>,
    /// the healthy mesh at the same angles (with a damage; else equal to `stiffness`)
    pub healthy: Vec<f64>,
    pub contact_ratio: f64,
    /// one mesh cycle of the first gear (rad), `2 pi / z1`
    pub mesh_period: f64,
    pub zones: Vec<Zone>,
}

/// The mesh stiffness over `cycles` mesh cycles, `pair.samples` points per zone (the zone
/// edges twice: the values each side of the jump). With a damage, the damaged tooth's pair is
/// the one entering contact at angle 0.
#[must_use]
pub fn mesh_stiffness(pair: &Pair, damage: Damage, cycles: u32) -> MeshStiffness {
    let (pb, g) = (pair.base_pitch, pair.path());
    let rb1 = pair.gears[0].rb;
    let period = 2.0 * PI / pair.gears[0].teeth;
    let eps = pair.contact_ratio();
    let frac = eps - eps.floor();
    // zone edges (in mesh cycles): every cycle start, every exit, the damage's edges
    let mut edges: Vec<f64> = (0..=cycles).map(f64::from).collect();
    if frac > 1e-9 {
        edges.extend((0..cycles).map(|c| c as f64 + frac));
    }
    if let Some((gi, d)) = damage {
        let radius = |s: f64| pair.contact_radii(s)[gi];
        edges.extend(
            fault::edges(Some(d), &pair.gears[gi], radius, g)
                .into_iter()
                .map(|s| s / pb)
                .filter(|&c| c < cycles as f64),
        );
    }
    edges.sort_by(f64::total_cmp);
    edges.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let n_max = eps.ceil() as i64 + 1;
    let in_contact = |c_mid: f64| -> Vec<i64> {
        // pair entering at cycle n is at s = (c - n) pb
        (-(n_max) - 1..=cycles as i64 + 1).filter(|&n| (0.0..=g).contains(&((c_mid - n as f64) * pb))).collect()
    };
    let mut out = MeshStiffness {
        angle: vec![],
        stiffness: vec![],
        healthy: vec![],
        contact_ratio: eps,
        mesh_period: period,
        zones: vec![],
    };
    for w in edges.windows(2) {
        let (a, b) = (w[0], w[1]);
        let pairs = in_contact(0.5 * (a + b));
        out.zones.push(Zone { start: a * period, end: b * period, pairs: pairs.len() as u32 });
        for i in 0..pair.samples {
            let c = a + (b - a) * i as f64 / (pair.samples - 1) as f64;
            let (mut k, mut kh) = (0.0, 0.0);
            for &n in &pairs {
                let s = ((c - n as f64) * pb).clamp(0.0, g);
                let h = pair_stiffness(pair, s, None);
                kh += h;
                k += if n == 0 && damage.is_some() { pair_stiffness(pair, s, damage) } else { h };
            }
            out.angle.push(c * period);
            out.stiffness.push(k);
            out.healthy.push(kh);
        }
    }
    let _ = rb1;
    out
}

/// The healthy mesh stiffness as the integrator's law over the mesh angle (2 pi per mesh
/// cycle): a spline per contact zone, kinks at the zone edges only.
#[must_use]
pub fn mesh_law(pair: &Pair) -> Piecewise {
    let eps = pair.contact_ratio();
    let frac = eps - eps.floor();
    let mut breaks = vec![0.0];
    if frac > 1e-9 && frac < 1.0 - 1e-9 {
        breaks.push(frac);
    }
    let (pb, g) = (pair.base_pitch, pair.path());
    let two_pi = 2.0 * PI;
    let splines = (0..breaks.len())
        .map(|i| {
            let (a, b) = (breaks[i], if i + 1 < breaks.len() { breaks[i + 1] } else { 1.0 });
            let mid = 0.5 * (a + b);
            let js: Vec<i64> = (0..=eps.ceil() as i64).filter(|&j| (mid + j as f64) * pb <= g).collect();
            let n = pair.samples;
            let x: Vec<f64> = (0..n).map(|k| a + (b - a) * k as f64 / (n - 1) as f64).collect();
            let y = x
                .iter()
                .map(|&p| js.iter().map(|&j| pair_stiffness(pair, ((p + j as f64) * pb).clamp(0.0, g), None)).sum())
                .collect();
            Spline::natural(x.iter().map(|p| p * two_pi).collect(), y)
        })
        .collect();
    Piecewise { breaks: breaks.iter().map(|b| b * two_pi).collect(), end: two_pi, splines }
}

/// The drop a damage on gear `gi` causes over its tooth's contact, as a law over the fault
/// window's angle `x = 2 pi s / (p_b z_gi)` (the window switch of a gear of `z_gi` teeth):
/// `k_pair(s) - k_pair,damaged(s)`, kinks at the damage's edges.
#[must_use]
pub fn drop_law(pair: &Pair, gi: usize, damage: &ToothDamage) -> Piecewise {
    let (pb, g) = (pair.base_pitch, pair.path());
    let teeth = pair.gears[gi].teeth;
    let scale = 2.0 * PI / (pb * teeth);
    let radius = |s: f64| pair.contact_radii(s)[gi];
    let mut cuts = vec![0.0];
    cuts.extend(fault::edges(Some(damage), &pair.gears[gi], radius, g));
    cuts.push(g);
    let n = pair.samples;
    let splines = cuts
        .windows(2)
        .map(|w| {
            let s: Vec<f64> = (0..n).map(|k| w[0] + (w[1] - w[0]) * k as f64 / (n - 1) as f64).collect();
            let y = s
                .iter()
                .map(|&s| pair_stiffness(pair, s, None) - pair_stiffness(pair, s, Some((gi, damage))))
                .collect();
            Spline::natural(s.iter().map(|s| s * scale).collect(), y)
        })
        .collect();
    Piecewise { breaks: cuts[..cuts.len() - 1].iter().map(|s| s * scale).collect(), end: g * scale, splines }
}
