//! Involute spur geometry of an external or internal (annulus) gear and of a pair: base, root
//! and tip circles, tooth half-thickness angles, the path of contact along the line of action
//! and the contact ratio (ISO 21771 notation; internal gears as in Chen & Shao 2013).

use crate::error::{check_range, ModelError};
use crate::spec::GearGeometry;
use std::f64::consts::PI;

/// `inv a = tan a - a`
#[must_use]
pub fn involute(a: f64) -> f64 {
    a.tan() - a
}

/// One gear of a pair.
#[derive(Debug, Clone)]
pub struct Gear {
    pub teeth: f64,
    pub shift: f64,
    pub internal: bool,
    /// pitch, base, tip and root radii (m)
    pub r: f64,
    pub rb: f64,
    pub ra: f64,
    pub rf: f64,
    /// bore radius (external) or outer rim radius (internal), m
    pub body: f64,
    alpha: f64,
}

impl Gear {
    /// Half-thickness angle of the tooth at radius `r` (rad, seen from the gear centre). The
    /// involute above the base circle; below it (an external gear whose root circle is inside
    /// its base circle) the flank is taken as the radial line from the base circle down to the
    /// root circle (Tian 2004; Chaari et al. 2009).
    #[must_use]
    pub fn half_angle(&self, r: f64) -> f64 {
        let ar = (self.rb / r.max(self.rb)).min(1.0).acos();
        if self.internal {
            // the space of an annulus is an external tooth: tooth = pitch angle - space
            PI / (2.0 * self.teeth) - involute(self.alpha) + involute(ar)
        } else {
            (PI / 2.0 + 2.0 * self.shift * self.alpha.tan()) / self.teeth + involute(self.alpha) - involute(ar)
        }
    }

    /// Distance from the root along the tooth centreline of the flank point at radius `r`.
    #[must_use]
    pub fn along(&self, r: f64) -> f64 {
        let root = self.rf * self.half_angle(self.rf).cos();
        (r * self.half_angle(r).cos() - root).abs()
    }

    /// Involute arc length from the base circle to radius `r` (m).
    #[must_use]
    pub fn arc(&self, r: f64) -> f64 {
        (r * r - self.rb * self.rb).max(0.0) / (2.0 * self.rb)
    }
}

/// A meshing pair: the first gear drives (the pinion; the planet of a ring mesh).
#[derive(Debug, Clone)]
pub struct Pair {
    pub gears: [Gear; 2],
    pub internal: bool,
    /// standard and working pressure angles (rad), centre distance (m), base pitch (m)
    pub alpha: f64,
    pub alpha_w: f64,
    pub centre_distance: f64,
    pub base_pitch: f64,
    /// distance from the first gear's base-circle tangent point to the start and end of contact
    /// along the line of action (m)
    pub l_start: f64,
    pub l_end: f64,
    pub young: f64,
    pub poisson: f64,
    pub width: f64,
    pub foundation: bool,
    pub samples: usize,
}

impl Pair {
    /// The pair of `z1` (first) and `z2` teeth; `internal`: the second is an annulus.
    pub fn new(g: &GearGeometry, z1: u32, z2: u32, internal: bool, field: &str) -> Result<Pair, ModelError> {
        let m = check_range(&format!("{field}.module"), g.module, 1e-5, 1.0)?;
        let width = check_range(&format!("{field}.face_width"), g.face_width, 1e-5, 10.0)?;
        let alpha = check_range(&format!("{field}.pressure_angle_deg"), g.pressure_angle_deg, 10.0, 35.0)?.to_radians();
        let young = check_range(&format!("{field}.young"), g.young, 1e6, 1e13)?;
        let poisson = check_range(&format!("{field}.poisson"), g.poisson, 0.0, 0.49)?;
        let ha = check_range(&format!("{field}.addendum"), g.addendum, 0.3, 2.0)?;
        let hf = check_range(&format!("{field}.dedendum"), g.dedendum, ha, 3.0)?;
        for (i, x) in g.shift.iter().enumerate() {
            check_range(
                &format!("{field}.shift[{i}]"),
                *x,
                if internal { 0.0 } else { -1.0 },
                if internal { 0.0 } else { 1.5 },
            )?;
        }
        let samples = check_range(&format!("{field}.samples"), g.samples as f64, 4.0, 4096.0)? as usize;
        let bad = |f: &str, v: f64, allowed: String| ModelError::InvalidParameter {
            field: format!("{field}.{f}"),
            value: v,
            allowed,
        };
        let min_teeth = if internal { 1.0 } else { 6.0 };
        for (i, z) in [z1, z2].into_iter().enumerate() {
            if (z as f64) < min_teeth || z > 10_000 {
                return Err(bad("teeth", z as f64, format!("tooth count {} in [{min_teeth}, 10000]", i + 1)));
            }
        }
        if internal && z2 < z1 + 6 {
            return Err(bad("teeth", z2 as f64, format!("annulus teeth above the planet's + 5 ({z1})")));
        }
        let mk = |z: u32, x: f64, int: bool, body: Option<f64>| -> Gear {
            let z = z as f64;
            let r = m * z / 2.0;
            let (ra, rf) = if int { (r - ha * m, r + hf * m) } else { (r + (ha + x) * m, r - (hf - x) * m) };
            let body = body.unwrap_or(if int { rf + 3.0 * m } else { 0.5 * rf });
            Gear { teeth: z, shift: x, internal: int, r, rb: r * alpha.cos(), ra, rf, body, alpha }
        };
        let body = g.body_radius.map(|b| [Some(b[0]), Some(b[1])]).unwrap_or([None, None]);
        let g1 = mk(z1, g.shift[0], false, body[0]);
        let g2 = mk(z2, g.shift[1], internal, body[1]);
        for (i, gr) in [&g1, &g2].into_iter().enumerate() {
            let ok = if gr.internal {
                gr.body > gr.rf * 1.0001 && gr.body < 2.0 * gr.rf
            } else {
                gr.body > 0.0 && gr.body < gr.rf
            };
            if !ok {
                let allowed = if gr.internal {
                    "outer rim radius above the root radius"
                } else {
                    "bore radius in (0, root radius)"
                };
                return Err(bad(&format!("body_radius[{i}]"), gr.body, allowed.into()));
            }
            if gr.internal && gr.ra <= gr.rb {
                return Err(bad("addendum", ha, "an annulus tip circle outside its base circle".into()));
            }
            if !gr.internal && gr.half_angle(gr.ra) <= 0.0 {
                return Err(bad("addendum", ha, format!("teeth not pointed at the tip (gear {})", i + 1)));
            }
        }
        let (alpha_w, a_w, l_start) = if internal {
            let a = g2.r - g1.r;
            (alpha, a, (g2.ra * g2.ra - g2.rb * g2.rb).sqrt() - a * alpha.sin())
        } else {
            // inv a_w = inv a + 2 tan a (x1 + x2) / (z1 + z2)
            let target = involute(alpha) + 2.0 * alpha.tan() * (g.shift[0] + g.shift[1]) / (g1.teeth + g2.teeth);
            let mut aw = alpha;
            for _ in 0..50 {
                let f = involute(aw) - target;
                aw -= f / aw.tan().powi(2);
            }
            let a = (g1.rb + g2.rb) / aw.cos();
            (aw, a, a * aw.sin() - (g2.ra * g2.ra - g2.rb * g2.rb).sqrt())
        };
        let l_end = (g1.ra * g1.ra - g1.rb * g1.rb).sqrt();
        if l_start <= 0.0 {
            return Err(bad(
                "teeth",
                z1 as f64,
                "a pair without interference: contact starts below the base circle of gear 1".into(),
            ));
        }
        let base_pitch = PI * m * alpha.cos();
        let pair = Pair {
            gears: [g1, g2],
            internal,
            alpha,
            alpha_w,
            centre_distance: a_w,
            base_pitch,
            l_start,
            l_end,
            young,
            poisson,
            width,
            foundation: g.foundation,
            samples,
        };
        let eps = pair.contact_ratio();
        if !(1.0..4.0).contains(&eps) {
            return Err(bad("addendum", ha, format!("a contact ratio in [1, 4) (this pair: {eps:.3})")));
        }
        Ok(pair)
    }

    /// Contact ratio `eps = g / p_b`, the path of contact over the base pitch: external
    /// `[sqrt(ra1^2 - rb1^2) + sqrt(ra2^2 - rb2^2) - a_w sin a_w] / p_b`, internal
    /// `[sqrt(ra1^2 - rb1^2) - sqrt(ra2^2 - rb2^2) + a sin a] / p_b`.
    #[must_use]
    pub fn contact_ratio(&self) -> f64 {
        (self.l_end - self.l_start) / self.base_pitch
    }

    /// Length of the path of contact (m).
    #[must_use]
    pub fn path(&self) -> f64 {
        self.l_end - self.l_start
    }

    /// Contact radii on the two gears at `s` (m along the line of action from the start of
    /// contact).
    #[must_use]
    pub fn contact_radii(&self, s: f64) -> [f64; 2] {
        let [g1, g2] = &self.gears;
        let l1 = self.l_start + s;
        let l2 = if self.internal {
            l1 + self.centre_distance * self.alpha_w.sin()
        } else {
            self.centre_distance * self.alpha_w.sin() - l1
        };
        [g1.rb.hypot(l1), g2.rb.hypot(l2)]
    }
}
