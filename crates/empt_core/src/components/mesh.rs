//! What spur pairs and planetary stages share: a mesh's stiffness levels over the mesh cycle and
//! their mean, the mesh element (damping from a ratio resolved at assembly), its
//! transmission-error terms, and the tooth-fault windows that cut the stiffness while a damaged
//! tooth is in contact (docs/model.md §1, "Mesh stiffness" and "Tooth fault").

use crate::error::{check_nonneg, check_range, ModelError};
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
}

impl MeshLevels {
    /// Validate a mesh description and read its stiffness levels.
    pub fn check(m: &MeshSpec, field: &str) -> Result<MeshLevels, ModelError> {
        let r = levels(&m.stiffness, &format!("{field}.stiffness"))?;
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

fn levels(st: &Stiffness, field: &str) -> Result<MeshLevels, ModelError> {
    let ml = |breaks: Vec<f64>, levels: Vec<f64>, contact_ratio: f64| Ok(MeshLevels { breaks, levels, contact_ratio });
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
            ml(phase.iter().map(|p| p * TWO_PI).collect(), k.clone(), 1.6)
        }
    }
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

/// A fault's stiffness drops (single contact, double contact), validated.
pub(crate) fn fault_drops(fault: &ToothFault, ff: &str) -> Result<(f64, f64), ModelError> {
    let (ds, dd) = fault.stiffness_drop.pair();
    check_nonneg(&format!("{ff}.stiffness_drop"), ds)?;
    check_nonneg(&format!("{ff}.stiffness_drop"), dd)?;
    Ok((ds, dd))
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
    (drop_single, drop_double): (f64, f64),
) -> FaultDrop {
    let (mesh_coef, mesh_offset) = b.switch_angle(mesh);
    let coef: Vec<(usize, f64)> = mesh_coef.iter().map(|&(n, c)| (n, c / teeth)).collect();
    let offset = mesh_offset / teeth - TWO_PI * tooth as f64 / teeth - shift;
    let switch = b.switch(Switch {
        name,
        coef,
        kappa_coef: 0.0,
        offset,
        breakpoints: vec![0.0, (TWO_PI * contact_ratio / teeth).min(TWO_PI * 0.999)],
        active: false,
    });
    FaultDrop { switch, drop_single, drop_double }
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
