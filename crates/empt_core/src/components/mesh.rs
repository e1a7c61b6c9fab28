//! What spur pairs and planetary stages share: a mesh's stiffness levels over the mesh cycle and
//! their mean, the mesh element (damping from a ratio resolved at assembly), its
//! transmission-error terms, and the tooth-fault windows that cut the stiffness while a damaged
//! tooth is in contact (docs/model.md §1, "Mesh stiffness" and "Tooth fault").

use crate::error::{check_nonneg, check_range, ModelError};
use crate::gears::{self, Pair, Piecewise, Spline};
use crate::spec::{MeshSpec, Stiffness, ToothFault};
use crate::system::builder::{Builder, Damping, RawElement};
use crate::system::{Element, ElementKind, FaultDrop, StiffnessLaw, Switch, TeRotation, TeTerm};
use std::f64::consts::PI;

const TWO_PI: f64 = 2.0 * PI;

/// A mesh's stiffness over one mesh cycle: `levels[i]` from `breaks[i]` (rad of the mesh angle,
/// the first 0) to the next break (the last to 2 pi).
pub(crate) struct MeshLevels {
    pub breaks: Vec<f64>,
    pub levels: Vec<f64>,
    pub contact_ratio: f64,
    /// a smooth law (kinds "smooth" and "geometry"); `levels` are then its segment means
    pub smooth: Option<Piecewise>,
    /// the gear pair of a "geometry" stiffness (for geometric tooth damage)
    pub pair: Option<Pair>,
}

/// The two gears of a mesh, for a stiffness from geometry: (first teeth, second teeth, the
/// second is an annulus).
pub(crate) type MeshGears = (u32, u32, bool);

impl MeshLevels {
    /// Validate a mesh description and read its stiffness levels.
    pub fn check(m: &MeshSpec, field: &str, gears: MeshGears) -> Result<MeshLevels, ModelError> {
        let r = levels(&m.stiffness, &format!("{field}.stiffness"), gears)?;
        check_range(&format!("{field}.damping_ratio"), m.damping_ratio, 0.0, 10.0)?;
        if let Some(c) = m.damping {
            check_nonneg(&format!("{field}.damping"), c)?;
        }
        check_range(&format!("{field}.half_backlash"), m.half_backlash, 0.0, 0.1)?;
        for (i, te) in m.transmission_error.iter().enumerate() {
            check_range(&format!("{field}.transmission_error[{i}].amplitude"), te.amplitude, -1e-2, 1e-2)?;
            check_range(&format!("{field}.transmission_error[{i}].harmonic"), te.harmonic, -1e4, 1e4)?;
            check_range(&format!("{field}.transmission_error[{i}].phase"), te.phase, -1e6, 1e6)?;
        }
        Ok(r)
    }

    /// Time-averaged stiffness (modal analysis, healthy).
    #[must_use]
    pub fn mean(&self) -> f64 {
        if let Some(t) = &self.smooth {
            return t.mean();
        }
        let (breaks, levels) = (&self.breaks, &self.levels);
        let mut s = 0.0;
        for i in 0..levels.len() {
            let end = if i + 1 < breaks.len() { breaks[i + 1] } else { TWO_PI };
            s += levels[i] * (end - breaks[i]);
        }
        s / TWO_PI
    }

    /// The stiffness law of a mesh on the mesh-angle switch `switch` with fault windows `faults`.
    #[must_use]
    pub fn law(&self, switch: usize, faults: Vec<FaultDrop>) -> StiffnessLaw {
        if let Some(t) = &self.smooth {
            return StiffnessLaw::Smooth { switch, table: t.clone(), faults };
        }
        if self.levels.len() == 1 && faults.is_empty() {
            StiffnessLaw::Constant(self.levels[0])
        } else {
            StiffnessLaw::Switched { switch, levels: self.levels.clone(), faults }
        }
    }

    /// The mesh-angle switch `sum coef theta + offset` (raw nodes) cut at the stiffness breaks.
    pub fn switch(&self, b: &mut Builder, name: String, coef: Vec<(usize, f64)>, offset: f64) -> usize {
        b.switch(Switch { name, coef, kappa_coef: 0.0, offset, breakpoints: self.breaks.clone(), active: false })
    }
}

fn levels(st: &Stiffness, field: &str, gears: MeshGears) -> Result<MeshLevels, ModelError> {
    let ml = |breaks: Vec<f64>, levels: Vec<f64>, contact_ratio: f64| {
        Ok(MeshLevels { breaks, levels, contact_ratio, smooth: None, pair: None })
    };
    let smooth = |t: Piecewise, contact_ratio: f64, pair: Option<Pair>| MeshLevels {
        breaks: t.breaks.clone(),
        levels: t.segment_means(),
        contact_ratio,
        smooth: Some(t),
        pair,
    };
    match st {
        Stiffness::Constant { k } => {
            check_nonneg(&format!("{field}.k"), *k)?;
            ml(vec![0.0], vec![*k], 1.0)
        }
        Stiffness::Rectangular { k_min, k_max, contact_ratio } => {
            check_nonneg(&format!("{field}.k_min"), *k_min)?;
            check_range(&format!("{field}.k_max"), *k_max, *k_min, f64::INFINITY)?;
            check_range(&format!("{field}.contact_ratio"), *contact_ratio, 1.0, 2.0)?;
            let eps = *contact_ratio;
            if eps <= 1.0 + 1e-12 {
                ml(vec![0.0], vec![*k_min], eps)
            } else if eps >= 2.0 - 1e-12 {
                ml(vec![0.0], vec![*k_max], eps)
            } else {
                ml(vec![0.0, TWO_PI * (eps - 1.0)], vec![*k_max, *k_min], eps)
            }
        }
        Stiffness::Table { phase, k } => {
            check_points(phase, k, field)?;
            ml(phase.iter().map(|p| p * TWO_PI).collect(), k.clone(), 1.6)
        }
        Stiffness::Smooth { phase, k, kinks } => {
            check_points(phase, k, field)?;
            let mut cuts = vec![0.0];
            for (i, &c) in kinks.iter().enumerate() {
                check_range(&format!("{field}.kinks[{i}]"), c, 0.0, 1.0 - 1e-9)?;
                cuts.push(c);
            }
            cuts.sort_by(f64::total_cmp);
            cuts.dedup();
            cuts.push(1.0);
            // the periodic continuation: the first point again at phase 1
            let mut pts: Vec<(f64, f64)> = phase.iter().copied().zip(k.iter().copied()).collect();
            pts.push((1.0, k[0]));
            let mut splines = vec![];
            for (si, w) in cuts.windows(2).enumerate() {
                // the points of the stretch, its ends by linear interpolation between neighbours
                let at = |x: f64| -> f64 {
                    let j = pts.partition_point(|p| p.0 <= x).clamp(1, pts.len() - 1);
                    let (a, b) = (pts[j - 1], pts[j]);
                    if b.0 > a.0 {
                        a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0)
                    } else {
                        a.1
                    }
                };
                let mut xs = vec![w[0]];
                let mut ys = vec![at(w[0])];
                for p in &pts {
                    if p.0 > w[0] + 1e-12 && p.0 < w[1] - 1e-12 {
                        xs.push(p.0);
                        ys.push(p.1);
                    }
                }
                xs.push(w[1]);
                ys.push(at(w[1] - 1e-15));
                if xs.len() < 2 {
                    return Err(ModelError::InvalidParameter {
                        field: format!("{field}.kinks[{si}]"),
                        value: w[0],
                        allowed: "kinks apart".into(),
                    });
                }
                splines.push(Spline::natural(xs.iter().map(|x| x * TWO_PI).collect(), ys));
            }
            let t =
                Piecewise { breaks: cuts[..cuts.len() - 1].iter().map(|c| c * TWO_PI).collect(), end: TWO_PI, splines };
            Ok(smooth(t, 1.6, None))
        }
        Stiffness::Geometry(g) => {
            let pair = Pair::new(g, gears.0, gears.1, gears.2, field)?;
            let eps = pair.contact_ratio();
            if eps >= 2.0 {
                return Err(ModelError::InvalidParameter {
                    field: format!("{field}.addendum"),
                    value: g.addendum,
                    allowed: format!(
                        "a contact ratio below 2 in a model (this pair: {eps:.3}); mesh_stiffness takes any"
                    ),
                });
            }
            let t = gears::mesh_law(&pair);
            Ok(smooth(t, eps, Some(pair)))
        }
    }
}

/// Table points: same non-zero length, phases from 0 increasing below 1, stiffness >= 0.
fn check_points(phase: &[f64], k: &[f64], field: &str) -> Result<(), ModelError> {
    if phase.is_empty() || phase.len() != k.len() {
        return Err(ModelError::InvalidParameter {
            field: format!("{field}.k"),
            value: k.len() as f64,
            allowed: format!("same non-zero length as `{field}.phase` ({})", phase.len()),
        });
    }
    if phase[0] != 0.0 {
        return Err(ModelError::InvalidParameter {
            field: format!("{field}.phase[0]"),
            value: phase[0],
            allowed: "0".into(),
        });
    }
    for i in 0..phase.len() {
        let lo = if i == 0 { 0.0 } else { phase[i - 1] + 1e-12 };
        check_range(&format!("{field}.phase[{i}]"), phase[i], lo, 1.0 - 1e-12)?;
        check_nonneg(&format!("{field}.k[{i}]"), k[i])?;
    }
    Ok(())
}

/// A tooth count in [1, 100000], as a float.
pub(crate) fn check_teeth(field: &str, n: u32) -> Result<f64, ModelError> {
    if n == 0 || n > 100_000 {
        return Err(ModelError::InvalidParameter {
            field: field.to_string(),
            value: n as f64,
            allowed: "integer in [1, 100000]".into(),
        });
    }
    Ok(n as f64)
}

/// How a fault lowers the stiffness: (single, double) drops, or a drop profile over the
/// window from a geometric damage.
pub(crate) struct FaultShape {
    pub drops: (f64, f64),
    pub profile: Option<Piecewise>,
}

/// A fault's stiffness drops (single contact, double contact), validated; a geometric
/// `damage` on gear `gear_index` (0 first, 1 second) of the mesh `levels` gives its profile.
pub(crate) fn fault_drops(
    fault: &ToothFault,
    ff: &str,
    levels: &MeshLevels,
    gear_index: usize,
) -> Result<FaultShape, ModelError> {
    match (&fault.stiffness_drop, &fault.damage) {
        (Some(d), None) => {
            let (ds, dd) = d.pair();
            check_nonneg(&format!("{ff}.stiffness_drop"), ds)?;
            check_nonneg(&format!("{ff}.stiffness_drop"), dd)?;
            Ok(FaultShape { drops: (ds, dd), profile: None })
        }
        (None, Some(dmg)) => {
            let Some(pair) = &levels.pair else {
                return Err(ModelError::Parse {
                    field: format!("{ff}.damage"),
                    message: "a geometric damage needs the mesh's stiffness from geometry (kind = \"geometry\"); give `stiffness_drop` otherwise".into(),
                });
            };
            gears::fault::check(dmg, &pair.gears[gear_index], pair.width, &format!("{ff}.damage"))?;
            Ok(FaultShape { drops: (0.0, 0.0), profile: Some(gears::drop_law(pair, gear_index, dmg)) })
        }
        (Some(_), Some(_)) => Err(ModelError::Parse {
            field: format!("{ff}.damage"),
            message: "give `stiffness_drop` or `damage`, not both".into(),
        }),
        (None, None) => Err(ModelError::Parse {
            field: format!("{ff}.stiffness_drop"),
            message: "missing field `stiffness_drop` (or a geometric `damage`)".into(),
        }),
    }
}

/// The damaged tooth's index is on a gear of `teeth` teeth.
pub(crate) fn check_tooth(fault: &ToothFault, ff: &str, teeth: f64) -> Result<(), ModelError> {
    if fault.tooth as f64 >= teeth {
        return Err(ModelError::InvalidParameter {
            field: format!("{ff}.tooth"),
            value: fault.tooth as f64,
            allowed: format!("tooth index in [0, {}]", teeth as u32 - 1),
        });
    }
    Ok(())
}

/// The window switch of a damaged tooth on a gear of `teeth` teeth in the mesh of switch
/// `mesh`: the mesh angle divided by the tooth count (less the tooth's position and `shift`), so
/// the window (segment 0) is one tooth's contact, `contact_ratio` mesh cycles. Returns the
/// fault drop of the new switch.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fault_window(
    b: &mut Builder,
    name: String,
    mesh: usize,
    teeth: f64,
    tooth: u32,
    shift: f64,
    contact_ratio: f64,
    shape: FaultShape,
) -> FaultDrop {
    let (drop_single, drop_double) = shape.drops;
    let (mesh_coef, mesh_offset) = b.switch_angle(mesh);
    let coef: Vec<(usize, f64)> = mesh_coef.iter().map(|&(n, c)| (n, c / teeth)).collect();
    let offset = mesh_offset / teeth - TWO_PI * tooth as f64 / teeth - shift;
    let switch = b.switch(Switch {
        name,
        coef,
        kappa_coef: 0.0,
        offset,
        breakpoints: match &shape.profile {
            // the profile's own cuts (a spall's edges), then its end
            Some(p) => p.breaks.iter().copied().chain(std::iter::once(p.end.min(TWO_PI * 0.999))).collect(),
            None => vec![0.0, (TWO_PI * contact_ratio / teeth).min(TWO_PI * 0.999)],
        },
        active: false,
    });
    FaultDrop { switch, drop_single, drop_double, profile: shape.profile }
}

/// The mesh element `name` along `row` (raw nodes, base radii): stiffness `law`, damping given
/// or from the ratio (for a spur pair on the wheel-only equivalent mass `wheel` = (node, base
/// radius), docs/model.md §6), transmission error on the rotations `roles`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn mesh_element(
    name: String,
    component: &str,
    mesh: &MeshSpec,
    field: &str,
    levels: &MeshLevels,
    law: StiffnessLaw,
    row: Vec<(usize, f64)>,
    roles: &[(&str, Vec<(usize, f64)>)],
    wheel: Option<(usize, f64)>,
) -> Result<RawElement, ModelError> {
    Ok(RawElement {
        el: Element {
            name,
            kind: ElementKind::Mesh,
            row: vec![],
            law,
            damping: mesh.damping.unwrap_or(0.0),
            half_backlash: mesh.half_backlash,
            damping_in_gap: mesh.damping_in_gap,
            te: te_terms(mesh, field, roles)?,
            mean_k: levels.mean(),
            component: component.to_string(),
        },
        row,
        damping: match mesh.damping {
            Some(_) => Damping::Given,
            None => Damping::Ratio { zeta: mesh.damping_ratio, wheel },
        },
    })
}

/// Transmission-error terms of a mesh; `roles` maps rotation names to angles of raw nodes.
fn te_terms(m: &MeshSpec, field: &str, roles: &[(&str, Vec<(usize, f64)>)]) -> Result<Vec<TeTerm>, ModelError> {
    m.transmission_error
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let (rotation, angle) = if t.rotation == "mesh" {
                (TeRotation::Mesh, vec![])
            } else {
                match roles.iter().find(|r| r.0 == t.rotation) {
                    Some(r) => (TeRotation::Gear, r.1.clone()),
                    None => {
                        let allowed: Vec<&str> = std::iter::once("mesh").chain(roles.iter().map(|r| r.0)).collect();
                        return Err(ModelError::Parse {
                            field: format!("{field}.transmission_error[{i}].rotation"),
                            message: format!("unknown rotation `{}`; allowed: {}", t.rotation, allowed.join(", ")),
                        });
                    }
                }
            };
            Ok(TeTerm { amplitude: t.amplitude, harmonic: t.harmonic, rotation, angle, rate: 0.0, phase: t.phase })
        })
        .collect()
}

/// A TE term's angle per radian of the nominal rotation: "mesh" terms follow the mesh angle
/// (`mesh_rate`), the others their gear's rotation.
pub(crate) fn te_rate(t: &TeTerm, mesh_rate: f64, kappa: &[f64]) -> f64 {
    let rot = match t.rotation {
        TeRotation::Mesh => mesh_rate.abs(),
        TeRotation::Gear => t.angle.iter().map(|&(d, c)| c * kappa[d]).sum::<f64>().abs(),
    };
    t.harmonic * rot
}
