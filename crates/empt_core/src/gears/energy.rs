//! The potential-energy terms of one loaded tooth (Yang & Lin 1987; Tian 2004; Chaari et al.
//! 2009) and of the contact between two teeth, as compliances (m/N) along the line of action.
//!
//! A tooth is a cantilever from its root circle to its tip, cut into sections along its
//! centreline: `d` the distance from the root, `t` the section thickness (loaded-side plus
//! back-side half-thickness), `b` the width. A contact force `F` at distance `d_c` from the
//! root, `h_c` from the centreline, makes the angle `alpha1` with the normal to the centreline:
//! `F_b = F cos alpha1` bends and shears the tooth, `F_a = F sin alpha1` compresses it, and
//! `M(d) = F_b (d_c - d) - F_a h_c` (Tian 2004). Stored energy `U = F^2 / (2k)` gives each
//! compliance `1/k` below.

/// One section of a tooth.
#[derive(Debug, Clone, Copy)]
pub struct Section {
    /// distance from the root along the centreline (m)
    pub d: f64,
    /// thickness (m)
    pub t: f64,
    /// width (m)
    pub b: f64,
    /// area removed from the loaded side (m^2) and its second moment about the section's
    /// centre (m^4) (a spall)
    pub lost_area: f64,
    pub lost_inertia: f64,
}

impl Section {
    #[must_use]
    pub fn area(&self) -> f64 {
        self.t * self.b - self.lost_area
    }
    #[must_use]
    pub fn inertia(&self) -> f64 {
        self.b * self.t.powi(3) / 12.0 - self.lost_inertia
    }
}

/// Where and how the force acts on a tooth.
#[derive(Debug, Clone, Copy)]
pub struct ToothLoad {
    /// distance of the contact point from the root along the centreline (m)
    pub d_c: f64,
    /// distance of the contact point from the centreline (m)
    pub h_c: f64,
    /// angle of the force to the normal of the centreline (rad)
    pub alpha1: f64,
}

/// Trapezoid rule of `f(section)` over the sections (ordered by `d`, up to the contact).
fn integrate(sections: &[Section], f: impl Fn(&Section) -> f64) -> f64 {
    sections.windows(2).map(|w| 0.5 * (f(&w[0]) + f(&w[1])) * (w[1].d - w[0].d)).sum()
}

/// Bending: `1/k_b = int [cos a1 (d_c - d) - h_c sin a1]^2 / (E I(d)) dd` (Tian 2004, eq. for
/// U_b = int M^2 / (2 E I)); a uniform cantilever loaded at its end gives `4 l^3 / (E b t^3)`.
#[must_use]
pub fn bending(sections: &[Section], load: &ToothLoad, young: f64) -> f64 {
    let (c, s) = (load.alpha1.cos(), load.alpha1.sin());
    integrate(sections, |x| (c * (load.d_c - x.d) - load.h_c * s).powi(2) / (young * x.inertia()))
}

/// Shear: `1/k_s = int 1.2 cos^2 a1 / (G A(d)) dd`, shear factor 1.2 of a rectangle,
/// `G = E / (2 (1 + nu))` (Yang & Lin 1987; Tian 2004).
#[must_use]
pub fn shear(sections: &[Section], load: &ToothLoad, young: f64, poisson: f64) -> f64 {
    let g = young / (2.0 * (1.0 + poisson));
    let c2 = load.alpha1.cos().powi(2);
    integrate(sections, |x| 1.2 * c2 / (g * x.area()))
}

/// Axial compression: `1/k_a = int sin^2 a1 / (E A(d)) dd` (Tian 2004).
#[must_use]
pub fn axial(sections: &[Section], load: &ToothLoad, young: f64) -> f64 {
    let s2 = load.alpha1.sin().powi(2);
    integrate(sections, |x| s2 / (young * x.area()))
}

/// Hertzian contact of two teeth of one material: `1/k_h = 4 (1 - nu^2) / (pi E L)`,
/// independent of the load and of the contact position (Yang & Lin 1987, as used by Tian 2004
/// and Chaari et al. 2009).
#[must_use]
pub fn hertz(young: f64, poisson: f64, width: f64) -> f64 {
    4.0 * (1.0 - poisson * poisson) / (std::f64::consts::PI * young * width)
}

/// Sainsot, Velex & Duverger (2004) fillet-foundation coefficients (A, B, C, D, E, F) of
/// `X*(h_f, theta_f) = A/theta_f^2 + B h_f^2 + C h_f/theta_f + D/theta_f + E h_f + F`, for
/// L*, M*, P*, Q* (as tabulated in Sainsot et al. 2004 and Chaari et al. 2009).
const SAINSOT: [[f64; 6]; 4] = [
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
];

fn sainsot_coef(i: usize, h_f: f64, theta_f: f64) -> f64 {
    let [a, b, c, d, e, f] = SAINSOT[i];
    a / (theta_f * theta_f) + b * h_f * h_f + c * h_f / theta_f + d / theta_f + e * h_f + f
}

/// Fillet-foundation deflection (Sainsot et al. 2004):
/// `1/k_f = cos^2 a1 / (E L) [L* (u_f/S_f)^2 + M* (u_f/S_f) + P* (1 + Q* tan^2 a1)]`, with
/// `u_f` the distance from the root circle to where the force line meets the centreline,
/// `S_f = 2 r_f theta_f` the root arc thickness, `h_f = r_f / r_int` (root over bore radius).
#[must_use]
pub fn foundation(young: f64, width: f64, alpha1: f64, u_f: f64, s_f: f64, h_f: f64, theta_f: f64) -> f64 {
    let (l, m, p, q) = (
        sainsot_coef(0, h_f, theta_f),
        sainsot_coef(1, h_f, theta_f),
        sainsot_coef(2, h_f, theta_f),
        sainsot_coef(3, h_f, theta_f),
    );
    let r = u_f / s_f;
    alpha1.cos().powi(2) / (young * width) * (l * r * r + m * r + p * (1.0 + q * alpha1.tan().powi(2)))
}
