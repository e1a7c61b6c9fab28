//! Assembly: from a [`ModelSpec`] component graph to a [`System`] of DOFs, elastic elements
//! (deflection rows), stiffness switches and machines.
//!
//! Every elastic element is a spring-damper along a deflection `d = a^T q` (MODEL.md §1):
//! a coupling's row holds +1/-1, a mesh's row holds base radii. The mass matrix is diagonal.
//! Time-varying mesh stiffness and tooth faults are piecewise constant functions of an angle
//! (a [`Switch`]); their boundaries are the events the integrators locate.

use crate::drag::DragModel;
use crate::error::{check_nonneg, check_positive, check_range, ModelError};
use crate::pmsm::PmsmParams;
use crate::profile::SpeedProfile;
use crate::spec::*;
use nalgebra::{DMatrix, DVector};
use std::collections::BTreeMap;
use std::f64::consts::PI;

const TWO_PI: f64 = 2.0 * PI;

/// A rotational degree of freedom (after rigid joints merge ports).
#[derive(Debug, Clone)]
pub struct Dof {
    pub name: String,
    pub ports: Vec<String>,
    pub inertia: f64,
    /// Driven kinematically (speed source): not a state.
    pub prescribed: Option<Prescribed>,
}

#[derive(Debug, Clone)]
pub struct Prescribed {
    /// fluctuation amplitude (rad/s) and order (per revolution of the nominal rotation)
    pub amplitude: f64,
    pub order: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElementKind {
    Coupling,
    Mesh,
}

/// Stiffness of an element as a function of the switch states.
#[derive(Debug, Clone)]
pub enum StiffnessLaw {
    Constant(f64),
    /// `levels[segment of switch]`, minus the drop of every active fault window.
    Switched {
        switch: usize,
        levels: Vec<f64>,
        faults: Vec<FaultDrop>,
    },
}

#[derive(Debug, Clone)]
pub struct FaultDrop {
    /// the window switch: active while its segment is 0
    pub switch: usize,
    pub drop_single: f64,
    pub drop_double: f64,
}

/// Static transmission error term `e = amp sin(rate * Phi(t) + phase)` along the line of action.
#[derive(Debug, Clone)]
pub struct TeTerm {
    pub amplitude: f64,
    pub harmonic: f64,
    pub rotation: TeRotation,
    /// the rotation as an angle `sum c theta` (raw nodes until assembly remaps them)
    pub angle: Vec<(usize, f64)>,
    /// angle per radian of the nominal reference rotation (harmonic x rotation rate)
    pub rate: f64,
    pub phase: f64,
}

/// A spring-damper along a deflection row.
#[derive(Debug, Clone)]
pub struct Element {
    pub name: String,
    pub kind: ElementKind,
    pub row: Vec<(usize, f64)>,
    pub law: StiffnessLaw,
    pub damping: f64,
    pub half_backlash: f64,
    /// damping acts in the backlash gap too ((4.4) as printed)
    pub damping_in_gap: bool,
    pub te: Vec<TeTerm>,
    /// time-averaged stiffness (modal analysis, healthy)
    pub mean_k: f64,
    /// the component that owns it (for labels)
    pub component: String,
}

/// An angle `s = sum c_j theta_j + offset` reduced modulo 2 pi, cut at `breakpoints`.
#[derive(Debug, Clone)]
pub struct Switch {
    pub name: String,
    pub coef: Vec<(usize, f64)>,
    /// `sum c_j kappa_j`: the angle's rate per radian of nominal rotation
    pub kappa_coef: f64,
    pub offset: f64,
    /// sorted, in [0, 2 pi), first is 0
    pub breakpoints: Vec<f64>,
    /// whether any element's stiffness depends on it (inactive switches raise no events)
    pub active: bool,
}

impl Switch {
    /// Segment containing the reduced angle `x` in [0, 2pi).
    #[must_use]
    pub fn segment_of(&self, x: f64) -> usize {
        match self.breakpoints.iter().rposition(|&b| b <= x) {
            Some(i) => i,
            None => self.breakpoints.len() - 1,
        }
    }
}

/// How a machine is driven.
#[derive(Debug, Clone)]
pub enum MachineDrive {
    VectorControl {
        profile: SpeedProfile,
        speed_kp: f64,
        speed_ki: f64,
        kp_d: f64,
        ki_d: f64,
        kp_q: f64,
        ki_q: f64,
        v_max: f64,
    },
    TorqueSource {
        torque: f64,
    },
    Resistive {
        resistance: f64,
    },
    /// diesel engine (2.1-2.2); states: lagged torque, Pade state, governor integral
    Engine {
        profile: SpeedProfile,
        gain: f64,
        delay: f64,
        time_constant: f64,
        kp: f64,
        ki: f64,
        friction: f64,
        pulsation: Vec<[f64; 3]>,
    },
}

#[derive(Debug, Clone)]
pub struct Machine {
    pub name: String,
    pub dof: usize,
    pub params: PmsmParams,
    pub drive: MachineDrive,
    pub leakage: f64,
    pub encoder_ppr: u32,
    /// first electrical state in the state vector (fluxes d, q; then controller states)
    pub state: usize,
}

impl Machine {
    #[must_use]
    pub fn n_states(&self) -> usize {
        match self.drive {
            MachineDrive::VectorControl { .. } => 5,
            MachineDrive::Engine { .. } => 3,
            MachineDrive::TorqueSource { .. } => 0,
            MachineDrive::Resistive { .. } => 2,
        }
    }
}

#[derive(Debug, Clone)]
pub struct TorqueInput {
    pub name: String,
    pub dof: usize,
    pub mean: f64,
    pub harmonics: Vec<[f64; 3]>,
}

#[derive(Debug, Clone)]
pub struct DragInput {
    pub name: String,
    pub dof: usize,
    pub model: DragModel,
}

/// A planetary stage's derived data, kept for frequencies and labels.
#[derive(Debug, Clone)]
pub struct StageInfo {
    pub name: String,
    pub kind: &'static str,
    pub sun: usize,
    pub carrier: usize,
    pub planets: Vec<usize>,
    pub teeth: (u32, u32, u32),
    /// mesh angle rate per rad of nominal rotation (mesh frequency = rate * w / 2pi)
    pub mesh_rate: f64,
    /// fault frequencies per rad of nominal rotation, per fault
    pub fault_rates: Vec<(String, f64)>,
}

/// The assembled power-train.
#[derive(Debug, Clone)]
pub struct System {
    pub name: String,
    pub dofs: Vec<Dof>,
    /// number of free (state) DOFs; they come first
    pub n_free: usize,
    pub elements: Vec<Element>,
    pub switches: Vec<Switch>,
    pub machines: Vec<Machine>,
    pub torques: Vec<TorqueInput>,
    pub drags: Vec<DragInput>,
    pub stages: Vec<StageInfo>,
    pub ports: BTreeMap<String, usize>,
    /// rigid-body mode, `kappa[ref] = 1`
    pub kappa: Vec<f64>,
    pub reference: usize,
    pub profile: SpeedProfile,
    pub n_states: usize,
    /// component names and types, in order
    pub components: Vec<(String, String)>,
}

struct Builder {
    ports: BTreeMap<String, usize>, // port -> raw node
    inertia: Vec<f64>,
    node_names: Vec<String>,
    parent: Vec<usize>,
    prescribed: Vec<Option<Prescribed>>,
}

impl Builder {
    fn node(&mut self, port: String, inertia: f64) -> usize {
        let id = self.inertia.len();
        self.ports.insert(port.clone(), id);
        self.inertia.push(inertia);
        self.node_names.push(port);
        self.parent.push(id);
        self.prescribed.push(None);
        id
    }
    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }
    fn port(&self, field: &str, name: &str) -> Result<usize, ModelError> {
        self.ports.get(name).copied().ok_or_else(|| ModelError::UnknownComponent {
            field: field.to_string(),
            name: name.to_string(),
            known: self.ports.keys().cloned().collect::<Vec<_>>().join(", "),
        })
    }
}

/// Pending element with raw node ids (remapped to DOFs after merging).
struct RawElement {
    el: Element,
    /// (node, coefficient)
    row: Vec<(usize, f64)>,
    /// damping ratio to resolve once inertias are known (None if damping given)
    zeta: Option<f64>,
    /// wheel-only equivalent mass for spur pairs (MODEL.md §6 zeta definition)
    zeta_mass: Option<(usize, f64)>,
}

struct RawSwitch {
    sw: Switch,
    coef: Vec<(usize, f64)>,
}

fn mesh_levels(st: &Stiffness, field: &str) -> Result<(Vec<f64>, Vec<f64>, f64), ModelError> {
    // returns (breakpoints, levels, contact ratio)
    match st {
        Stiffness::Constant { k } => {
            check_nonneg(&format!("{field}.k"), *k)?;
            Ok((vec![0.0], vec![*k], 1.0))
        }
        Stiffness::Rectangular { k_min, k_max, contact_ratio } => {
            check_nonneg(&format!("{field}.k_min"), *k_min)?;
            check_range(&format!("{field}.k_max"), *k_max, *k_min, f64::INFINITY)?;
            check_range(&format!("{field}.contact_ratio"), *contact_ratio, 1.0, 2.0)?;
            let eps = *contact_ratio;
            if eps <= 1.0 + 1e-12 {
                Ok((vec![0.0], vec![*k_min], eps))
            } else if eps >= 2.0 - 1e-12 {
                Ok((vec![0.0], vec![*k_max], eps))
            } else {
                Ok((vec![0.0, TWO_PI * (eps - 1.0)], vec![*k_max, *k_min], eps))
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
            Ok((phase.iter().map(|p| p * TWO_PI).collect(), k.clone(), 1.6))
        }
    }
}

fn mean_level(breaks: &[f64], levels: &[f64]) -> f64 {
    let mut s = 0.0;
    for i in 0..levels.len() {
        let end = if i + 1 < breaks.len() { breaks[i + 1] } else { TWO_PI };
        s += levels[i] * (end - breaks[i]);
    }
    s / TWO_PI
}

/// Validate a mesh description; returns (breakpoints, levels, contact ratio).
fn check_mesh(m: &MeshSpec, field: &str) -> Result<(Vec<f64>, Vec<f64>, f64), ModelError> {
    let r = mesh_levels(&m.stiffness, &format!("{field}.stiffness"))?;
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

fn check_teeth(field: &str, n: u32) -> Result<f64, ModelError> {
    if n == 0 || n > 100_000 {
        return Err(ModelError::InvalidParameter {
            field: field.to_string(),
            value: n as f64,
            allowed: "integer in [1, 100000]".into(),
        });
    }
    Ok(n as f64)
}

impl System {
    /// Assemble and validate a model description.
    ///
    /// # Errors
    /// A [`ModelError`] naming the offending field for any invalid parameter, unknown port,
    /// impossible tooth counts or disconnected train.
    pub fn build(spec: &ModelSpec) -> Result<System, ModelError> {
        let mut b =
            Builder { ports: BTreeMap::new(), inertia: vec![], node_names: vec![], parent: vec![], prescribed: vec![] };
        let mut raw_el: Vec<RawElement> = vec![];
        let mut raw_sw: Vec<RawSwitch> = vec![];
        let mut machines_raw: Vec<(usize, &PmsmSpec, String)> = vec![];
        let mut engines_raw: Vec<(usize, &EngineSpec, String)> = vec![];
        let mut torques_raw = vec![];
        let mut drags_raw = vec![];
        let mut stages_raw = vec![];
        let mut reference: Option<(usize, SpeedProfile)> = None;
        let mut names = std::collections::BTreeSet::new();
        let mut components = vec![];

        // pass 1: components that own ports
        for (ci, c) in spec.components.iter().enumerate() {
            let f = format!("components[{ci}]");
            if c.name().is_empty() {
                return Err(ModelError::Parse { field: format!("{f}.name"), message: "empty name".into() });
            }
            if !names.insert(c.name().to_string()) {
                return Err(ModelError::Parse {
                    field: format!("{f}.name"),
                    message: format!("duplicate component name `{}`", c.name()),
                });
            }
            let ty = match c {
                Component::Inertia(_) => "inertia",
                Component::Pmsm(_) => "pmsm",
                Component::Coupling(_) => "coupling",
                Component::Rigid(_) => "rigid",
                Component::Planetary(_) => "planetary",
                Component::Spur(_) => "spur",
                Component::SpeedSource(_) => "speed_source",
                Component::TorqueSource(_) => "torque_source",
                Component::Drag(_) => "drag",
                Component::Engine(_) => "engine",
            };
            components.push((c.name().to_string(), ty.to_string()));
            match c {
                Component::Inertia(s) => {
                    check_positive(&format!("{f}.inertia"), s.inertia)?;
                    b.node(s.name.clone(), s.inertia);
                }
                Component::Pmsm(s) => {
                    check_positive(&format!("{f}.inertia"), s.inertia)?;
                    let n = b.node(s.name.clone(), s.inertia);
                    machines_raw.push((n, s, f.clone()));
                    if let Drive::VectorControl { speed, .. } = &s.drive {
                        if reference.is_none() {
                            reference = Some((n, SpeedProfile::from_spec(speed, &format!("{f}.drive.speed"))?));
                        }
                    }
                }
                Component::Engine(s) => {
                    check_positive(&format!("{f}.inertia"), s.inertia)?;
                    let n = b.node(s.name.clone(), s.inertia);
                    engines_raw.push((n, s, f.clone()));
                    if reference.is_none() {
                        reference = Some((n, SpeedProfile::from_spec(&s.speed, &format!("{f}.speed"))?));
                    }
                }
                Component::SpeedSource(s) => {
                    let n = b.node(s.name.clone(), 0.0);
                    check_range(&format!("{f}.fluctuation"), s.fluctuation, -1e4, 1e4)?;
                    check_positive(&format!("{f}.fluctuation_order"), s.fluctuation_order)?;
                    b.prescribed[n] = Some(Prescribed { amplitude: s.fluctuation, order: s.fluctuation_order });
                    let p = SpeedProfile::from_spec(&s.speed, &format!("{f}.speed"))?;
                    // a speed source always defines the nominal rotation
                    reference = Some((n, p));
                }
                Component::Planetary(s) => {
                    let p = s.planets;
                    if p == 0 || p > 64 {
                        return Err(ModelError::InvalidParameter {
                            field: format!("{f}.planets"),
                            value: p as f64,
                            allowed: "integer in [1, 64]".into(),
                        });
                    }
                    let ns = check_teeth(&format!("{f}.teeth_sun"), s.teeth_sun)?;
                    check_teeth(&format!("{f}.teeth_planet"), s.teeth_planet)?;
                    let na = check_teeth(&format!("{f}.teeth_ring"), s.teeth_ring)?;
                    if s.teeth_ring != s.teeth_sun + 2 * s.teeth_planet {
                        return Err(ModelError::ToothCounts {
                            field: format!("{f}.teeth_ring"),
                            sun: s.teeth_sun,
                            planet: s.teeth_planet,
                            ring: s.teeth_ring,
                        });
                    }
                    let rbs = check_positive(&format!("{f}.base_radius_sun"), s.base_radius_sun)?;
                    let rbp = check_positive(&format!("{f}.base_radius_planet"), s.base_radius_planet)?;
                    let rbc = check_positive(&format!("{f}.base_radius_carrier"), s.base_radius_carrier)?;
                    let js = check_positive(&format!("{f}.inertia_sun"), s.inertia_sun)?;
                    let jp = check_positive(&format!("{f}.inertia_planet"), s.inertia_planet)?;
                    let jc = check_positive(&format!("{f}.inertia_carrier"), s.inertia_carrier)?;
                    let mp = check_nonneg(&format!("{f}.planet_mass"), s.planet_mass)?;
                    check_range(&format!("{f}.sun_ring_phase"), s.sun_ring_phase, -1e3, 1e3)?;
                    let (sb, sl, seps) = check_mesh(&s.sun_mesh, &format!("{f}.sun_mesh"))?;
                    let (rb, rl, reps) = check_mesh(&s.ring_mesh, &format!("{f}.ring_mesh"))?;
                    let psi: Vec<f64> = match &s.planet_angles {
                        Some(a) => {
                            if a.len() != p as usize {
                                return Err(ModelError::InvalidParameter {
                                    field: format!("{f}.planet_angles"),
                                    value: a.len() as f64,
                                    allowed: format!("one angle per planet ({p})"),
                                });
                            }
                            for (i, &x) in a.iter().enumerate() {
                                check_range(&format!("{f}.planet_angles[{i}]"), x, -TWO_PI, TWO_PI)?;
                            }
                            a.clone()
                        }
                        None => (0..p).map(|i| TWO_PI * i as f64 / p as f64).collect(),
                    };
                    let sun = b.node(format!("{}.sun", s.name), js);
                    // (3.3a): the carrier carries the planets' mass at the carrier base radius
                    let carrier = b.node(format!("{}.carrier", s.name), jc + p as f64 * mp * rbc * rbc);
                    let planets: Vec<usize> =
                        (0..p).map(|i| b.node(format!("{}.planet{}", s.name, i + 1), jp)).collect();
                    let gamma = TWO_PI * s.sun_ring_phase;
                    let mut fault_rates = vec![];
                    for i in 0..p as usize {
                        // (3.3b,c): d_sp = r_bs th_s + r_bp th_p - r_bc th_c ; d_ap = -r_bp th_p - r_bc th_c
                        let sw_sun = raw_sw.len();
                        raw_sw.push(RawSwitch {
                            sw: Switch {
                                name: format!("{}.sun_planet{}", s.name, i + 1),
                                coef: vec![],
                                kappa_coef: 0.0,
                                offset: -ns * psi[i],
                                breakpoints: sb.clone(),
                                active: false,
                            },
                            coef: vec![(sun, ns), (carrier, -ns)],
                        });
                        let sw_ring = raw_sw.len();
                        raw_sw.push(RawSwitch {
                            sw: Switch {
                                name: format!("{}.ring_planet{}", s.name, i + 1),
                                coef: vec![],
                                kappa_coef: 0.0,
                                offset: na * psi[i] + gamma,
                                breakpoints: rb.clone(),
                                active: false,
                            },
                            coef: vec![(carrier, na)],
                        });
                        let mut sun_faults = vec![];
                        let mut ring_faults = vec![];
                        for (fi, fault) in s.faults.iter().enumerate() {
                            let ff = format!("{f}.faults[{fi}]");
                            let (ds, dd) = fault.stiffness_drop.pair();
                            check_nonneg(&format!("{ff}.stiffness_drop"), ds)?;
                            check_nonneg(&format!("{ff}.stiffness_drop"), dd)?;
                            let gear = fault.gear.as_str();
                            // window switches: the mesh angle divided by the faulty gear's tooth
                            // count, so the window is one tooth's contact (eps mesh cycles)
                            let (teeth, targets): (f64, Vec<(bool, f64)>) = match gear {
                                "annulus" | "ring" => (na, vec![(false, 0.0)]),
                                "sun" => (ns, vec![(true, 0.0)]),
                                "planet" => {
                                    if fault.planet == 0 || fault.planet > p {
                                        return Err(ModelError::InvalidParameter {
                                            field: format!("{ff}.planet"),
                                            value: fault.planet as f64,
                                            allowed: format!("planet number in [1, {p}]"),
                                        });
                                    }
                                    if fault.planet as usize != i + 1 {
                                        continue;
                                    }
                                    // the tooth meets the ring half a planet revolution after the sun
                                    (s.teeth_planet as f64, vec![(true, 0.0), (false, PI)])
                                }
                                other => {
                                    return Err(ModelError::Parse {
                                        field: format!("{ff}.gear"),
                                        message: format!(
                                            "unknown gear `{other}` for a planetary stage; allowed: annulus, ring, sun, planet"
                                        ),
                                    })
                                }
                            };
                            if fault.tooth as f64 >= teeth {
                                return Err(ModelError::InvalidParameter {
                                    field: format!("{ff}.tooth"),
                                    value: fault.tooth as f64,
                                    allowed: format!("tooth index in [0, {}]", teeth as u32 - 1),
                                });
                            }
                            for (on_sun, shift) in targets {
                                let (mesh_sw, eps) =
                                    if on_sun { (&raw_sw[sw_sun], seps) } else { (&raw_sw[sw_ring], reps) };
                                let coef: Vec<(usize, f64)> =
                                    mesh_sw.coef.iter().map(|&(n, c)| (n, c / teeth)).collect();
                                let offset = mesh_sw.sw.offset / teeth - TWO_PI * fault.tooth as f64 / teeth - shift;
                                let idx = raw_sw.len();
                                raw_sw.push(RawSwitch {
                                    sw: Switch {
                                        name: format!("{}.fault{}.planet{}", s.name, fi, i + 1),
                                        coef: vec![],
                                        kappa_coef: 0.0,
                                        offset,
                                        breakpoints: vec![0.0, (TWO_PI * eps / teeth).min(TWO_PI * 0.999)],
                                        active: false,
                                    },
                                    coef,
                                });
                                let fd = FaultDrop { switch: idx, drop_single: ds, drop_double: dd };
                                if on_sun {
                                    sun_faults.push(fd)
                                } else {
                                    ring_faults.push(fd)
                                }
                            }
                            if i == 0 {
                                fault_rates.push((gear.to_string(), teeth));
                            }
                        }
                        for (is_sun, mesh, breaks, levels, swi, faults) in [
                            (true, &s.sun_mesh, &sb, &sl, sw_sun, sun_faults),
                            (false, &s.ring_mesh, &rb, &rl, sw_ring, ring_faults),
                        ] {
                            let row = if is_sun {
                                vec![(sun, rbs), (planets[i], rbp), (carrier, -rbc)]
                            } else {
                                vec![(planets[i], -rbp), (carrier, -rbc)]
                            };
                            let name = format!("{}.{}_planet{}", s.name, if is_sun { "sun" } else { "ring" }, i + 1);
                            let law = if levels.len() == 1 && faults.is_empty() {
                                StiffnessLaw::Constant(levels[0])
                            } else {
                                StiffnessLaw::Switched { switch: swi, levels: levels.clone(), faults }
                            };
                            raw_el.push(RawElement {
                                el: Element {
                                    name,
                                    kind: ElementKind::Mesh,
                                    row: vec![],
                                    law,
                                    damping: mesh.damping.unwrap_or(0.0),
                                    half_backlash: mesh.half_backlash,
                                    damping_in_gap: mesh.damping_in_gap,
                                    te: te_terms(
                                        mesh,
                                        &format!("{f}.{}", if is_sun { "sun_mesh" } else { "ring_mesh" }),
                                        &[
                                            ("sun", vec![(sun, 1.0), (carrier, -1.0)]),
                                            ("planet", vec![(planets[i], 1.0), (carrier, -1.0)]),
                                            ("carrier", vec![(carrier, 1.0)]),
                                        ],
                                    )?,
                                    mean_k: mean_level(breaks, levels),
                                    component: s.name.clone(),
                                },
                                row,
                                zeta: if mesh.damping.is_some() { None } else { Some(mesh.damping_ratio) },
                                zeta_mass: None,
                            });
                        }
                    }
                    stages_raw.push((
                        s.name.clone(),
                        sun,
                        carrier,
                        planets,
                        (s.teeth_sun, s.teeth_planet, s.teeth_ring),
                        fault_rates,
                        p,
                    ));
                }
                Component::Spur(s) => {
                    let np = check_teeth(&format!("{f}.teeth_pinion"), s.teeth_pinion)?;
                    let nw = check_teeth(&format!("{f}.teeth_wheel"), s.teeth_wheel)?;
                    let rbp = check_positive(&format!("{f}.base_radius_pinion"), s.base_radius_pinion)?;
                    let rbw = check_positive(&format!("{f}.base_radius_wheel"), s.base_radius_wheel)?;
                    let jp = check_positive(&format!("{f}.inertia_pinion"), s.inertia_pinion)?;
                    let jw = check_positive(&format!("{f}.inertia_wheel"), s.inertia_wheel)?;
                    check_range(&format!("{f}.phase"), s.phase, -1e3, 1e3)?;
                    let (br, lv, eps) = check_mesh(&s.mesh, &format!("{f}.mesh"))?;
                    let pin = b.node(format!("{}.pinion", s.name), jp);
                    let wh = b.node(format!("{}.wheel", s.name), jw);
                    let sw = raw_sw.len();
                    raw_sw.push(RawSwitch {
                        sw: Switch {
                            name: format!("{}.mesh", s.name),
                            coef: vec![],
                            kappa_coef: 0.0,
                            offset: TWO_PI * s.phase,
                            breakpoints: br.clone(),
                            active: false,
                        },
                        coef: vec![(pin, np)],
                    });
                    let mut faults = vec![];
                    let mut fault_rates = vec![];
                    for (fi, fault) in s.faults.iter().enumerate() {
                        let ff = format!("{f}.faults[{fi}]");
                        let (ds, dd) = fault.stiffness_drop.pair();
                        check_nonneg(&format!("{ff}.stiffness_drop"), ds)?;
                        check_nonneg(&format!("{ff}.stiffness_drop"), dd)?;
                        let teeth = match fault.gear.as_str() {
                            "pinion" => np,
                            "wheel" => nw,
                            other => {
                                return Err(ModelError::Parse {
                                    field: format!("{ff}.gear"),
                                    message: format!("unknown gear `{other}` for a spur pair; allowed: pinion, wheel"),
                                })
                            }
                        };
                        if fault.tooth as f64 >= teeth {
                            return Err(ModelError::InvalidParameter {
                                field: format!("{ff}.tooth"),
                                value: fault.tooth as f64,
                                allowed: format!("tooth index in [0, {}]", teeth as u32 - 1),
                            });
                        }
                        let idx = raw_sw.len();
                        raw_sw.push(RawSwitch {
                            sw: Switch {
                                name: format!("{}.fault{}", s.name, fi),
                                coef: vec![],
                                kappa_coef: 0.0,
                                offset: TWO_PI * s.phase / teeth - TWO_PI * fault.tooth as f64 / teeth,
                                breakpoints: vec![0.0, (TWO_PI * eps / teeth).min(TWO_PI * 0.999)],
                                active: false,
                            },
                            coef: vec![(pin, np / teeth)],
                        });
                        faults.push(FaultDrop { switch: idx, drop_single: ds, drop_double: dd });
                        fault_rates.push((fault.gear.clone(), teeth));
                    }
                    let law = if lv.len() == 1 && faults.is_empty() {
                        StiffnessLaw::Constant(lv[0])
                    } else {
                        StiffnessLaw::Switched { switch: sw, levels: lv.clone(), faults }
                    };
                    raw_el.push(RawElement {
                        el: Element {
                            name: format!("{}.mesh", s.name),
                            kind: ElementKind::Mesh,
                            row: vec![],
                            law,
                            damping: s.mesh.damping.unwrap_or(0.0),
                            half_backlash: s.mesh.half_backlash,
                            damping_in_gap: s.mesh.damping_in_gap,
                            te: te_terms(
                                &s.mesh,
                                &format!("{f}.mesh"),
                                &[("pinion", vec![(pin, 1.0)]), ("wheel", vec![(wh, 1.0)])],
                            )?,
                            mean_k: mean_level(&br, &lv),
                            component: s.name.clone(),
                        },
                        row: vec![(pin, rbp), (wh, -rbw)],
                        zeta: if s.mesh.damping.is_some() { None } else { Some(s.mesh.damping_ratio) },
                        zeta_mass: Some((wh, rbw)),
                    });
                    stages_raw.push((
                        s.name.clone(),
                        pin,
                        wh,
                        vec![],
                        (s.teeth_pinion, s.teeth_wheel, 0),
                        fault_rates,
                        0,
                    ));
                }
                _ => {}
            }
        }
        // pass 2: connections (rigid joints first so couplings see merged DOFs)
        for (ci, c) in spec.components.iter().enumerate() {
            let f = format!("components[{ci}]");
            if let Component::Rigid(s) = c {
                let a = b.port(&format!("{f}.between[0]"), &s.between[0])?;
                let bb = b.port(&format!("{f}.between[1]"), &s.between[1])?;
                let (ra, rb) = (b.find(a), b.find(bb));
                if ra != rb {
                    b.parent[rb] = ra;
                }
            }
        }
        for (ci, c) in spec.components.iter().enumerate() {
            let f = format!("components[{ci}]");
            match c {
                Component::Coupling(s) => {
                    let a = b.port(&format!("{f}.between[0]"), &s.between[0])?;
                    let bb = b.port(&format!("{f}.between[1]"), &s.between[1])?;
                    let k = match (&s.stiffness, &s.shaft) {
                        (Some(k), None) => check_nonneg(&format!("{f}.stiffness"), *k)?,
                        (None, Some(g)) => {
                            let gm = check_positive(&format!("{f}.shaft.shear_modulus"), g.shear_modulus)?;
                            let d_o = check_positive(&format!("{f}.shaft.outer_diameter"), g.outer_diameter)?;
                            let d_i = check_range(&format!("{f}.shaft.inner_diameter"), g.inner_diameter, 0.0, d_o)?;
                            let l = check_positive(&format!("{f}.shaft.length"), g.length)?;
                            // (2.4), hollow (5.5)
                            PI * gm * (d_o.powi(4) - d_i.powi(4)) / (32.0 * l)
                        }
                        _ => {
                            return Err(ModelError::Parse {
                                field: format!("{f}.stiffness"),
                                message: "give exactly one of `stiffness` or `shaft`".into(),
                            })
                        }
                    };
                    let j = check_nonneg(&format!("{f}.inertia"), s.inertia)?;
                    check_range(&format!("{f}.damping_ratio"), s.damping_ratio, 0.0, 10.0)?;
                    if let Some(c) = s.damping {
                        check_nonneg(&format!("{f}.damping"), c)?;
                    }
                    // coupling inertia: half to each side (5.6-5.7)
                    b.inertia[a] += 0.5 * j;
                    b.inertia[bb] += 0.5 * j;
                    raw_el.push(RawElement {
                        el: Element {
                            name: s.name.clone(),
                            kind: ElementKind::Coupling,
                            row: vec![],
                            law: StiffnessLaw::Constant(k),
                            damping: s.damping.unwrap_or(0.0),
                            half_backlash: 0.0,
                            damping_in_gap: false,
                            te: vec![],
                            mean_k: k,
                            component: s.name.clone(),
                        },
                        row: vec![(a, 1.0), (bb, -1.0)],
                        zeta: if s.damping.is_some() { None } else { Some(s.damping_ratio) },
                        zeta_mass: None,
                    });
                }
                Component::TorqueSource(s) => {
                    let n = b.port(&format!("{f}.port"), &s.port)?;
                    check_range(&format!("{f}.mean"), s.mean, -1e9, 1e9)?;
                    for (i, h) in s.harmonics.iter().enumerate() {
                        check_range(&format!("{f}.harmonics[{i}][0]"), h[0], -1e4, 1e4)?;
                        check_range(&format!("{f}.harmonics[{i}][1]"), h[1], -1e9, 1e9)?;
                        check_range(&format!("{f}.harmonics[{i}][2]"), h[2], -1e6, 1e6)?;
                    }
                    torques_raw.push((s.name.clone(), n, s.mean, s.harmonics.clone()));
                }
                Component::Drag(s) => {
                    let n = b.port(&format!("{f}.port"), &s.port)?;
                    s.model.validate(&format!("{f}.model"))?;
                    drags_raw.push((s.name.clone(), n, s.model.clone()));
                }
                _ => {}
            }
        }
        if let Some(r) = &spec.reference {
            let n = b.port("reference.port", &r.port)?;
            if reference.is_none() {
                reference = Some((n, SpeedProfile::from_spec(&r.speed, "reference.speed")?));
            }
        }
        let n_nodes = b.inertia.len();
        if n_nodes == 0 {
            return Err(ModelError::Parse {
                field: "components".into(),
                message: "no component with an inertia".into(),
            });
        }
        // merge nodes into DOFs; free DOFs first, prescribed after
        let mut root_of = vec![0; n_nodes];
        for i in 0..n_nodes {
            root_of[i] = b.find(i);
        }
        let mut roots: Vec<usize> = vec![];
        for i in 0..n_nodes {
            if !roots.contains(&root_of[i]) {
                roots.push(root_of[i]);
            }
        }
        let is_prescribed = |r: usize, b: &Builder| (0..n_nodes).any(|i| root_of[i] == r && b.prescribed[i].is_some());
        let mut order: Vec<usize> = roots.iter().copied().filter(|&r| !is_prescribed(r, &b)).collect();
        let n_free = order.len();
        order.extend(roots.iter().copied().filter(|&r| is_prescribed(r, &b)));
        let mut dof_of_node = vec![0; n_nodes];
        let mut dofs: Vec<Dof> = vec![];
        for (d, &r) in order.iter().enumerate() {
            let members: Vec<usize> = (0..n_nodes).filter(|&i| root_of[i] == r).collect();
            for &i in &members {
                dof_of_node[i] = d;
            }
            let presc = members.iter().find_map(|&i| b.prescribed[i].clone());
            dofs.push(Dof {
                name: b.node_names[members[0]].clone(),
                ports: members.iter().map(|&i| b.node_names[i].clone()).collect(),
                inertia: members.iter().map(|&i| b.inertia[i]).sum(),
                prescribed: presc,
            });
        }
        for (d, dof) in dofs.iter().enumerate().take(n_free) {
            if !(dof.inertia > 0.0) {
                return Err(ModelError::InvalidParameter {
                    field: format!("{}.inertia", dof.name),
                    value: dof.inertia,
                    allowed: format!("> 0 (DOF {d} has no inertia)"),
                });
            }
        }
        let remap = |row: &[(usize, f64)]| -> Vec<(usize, f64)> {
            let mut out: Vec<(usize, f64)> = vec![];
            for &(n, c) in row {
                let d = dof_of_node[n];
                if let Some(e) = out.iter_mut().find(|e| e.0 == d) {
                    e.1 += c;
                } else {
                    out.push((d, c));
                }
            }
            out.retain(|e| e.1 != 0.0);
            out
        };
        let ports: BTreeMap<String, usize> = b.ports.iter().map(|(k, &v)| (k.clone(), dof_of_node[v])).collect();
        let mut elements = vec![];
        for re in raw_el {
            let mut el = re.el;
            el.row = remap(&re.row);
            for t in el.te.iter_mut() {
                t.angle = remap(&t.angle);
            }
            if let Some(z) = re.zeta {
                // equivalent mass along the deflection: 1/m_e = sum a_j^2 / J_j (prescribed: infinite)
                let inv_m: f64 = el
                    .row
                    .iter()
                    .filter(|(d, _)| dofs[*d].prescribed.is_none())
                    .map(|(d, a)| a * a / dofs[*d].inertia)
                    .sum();
                let m_e = match re.zeta_mass {
                    // MODEL.md §6: zeta = c_g r_bw / (2 sqrt(k_g I_w)) for a spur pair
                    Some((wn, rbw)) => dofs[dof_of_node[wn]].inertia / (rbw * rbw),
                    None => {
                        if inv_m > 0.0 {
                            1.0 / inv_m
                        } else {
                            0.0
                        }
                    }
                };
                el.damping = 2.0 * z * (el.mean_k * m_e).sqrt(); // (2.5)
            }
            elements.push(el);
        }
        let mut switches: Vec<Switch> = raw_sw
            .into_iter()
            .map(|rs| {
                let mut s = rs.sw;
                s.coef = remap(&rs.coef);
                s
            })
            .collect();

        // rigid-body mode: null space of the stacked deflection rows (free + prescribed DOFs)
        let n = dofs.len();
        // (padded to square so the full V^T holds the whole null space)
        let mut a = DMatrix::<f64>::zeros(elements.len().max(n), n);
        for (i, e) in elements.iter().enumerate() {
            for &(d, c) in &e.row {
                a[(i, d)] = c;
            }
        }
        let svd = a.svd(false, true);
        let vt = svd.v_t.as_ref().ok_or_else(|| ModelError::Connectivity { field: "components".into(), modes: 0 })?;
        let smax = svd.singular_values.iter().cloned().fold(0.0, f64::max);
        let null: Vec<usize> = (0..n).filter(|&j| svd.singular_values[j] <= 1e-9 * smax.max(1e-300)).collect();
        if null.len() != 1 {
            return Err(ModelError::Connectivity { field: "components".into(), modes: null.len() });
        }
        let (ref_dof, profile) = match reference {
            Some((node, p)) => (dof_of_node[node], p),
            None => {
                return Err(ModelError::Parse {
                    field: "reference".into(),
                    message: "no speed is defined: give a vector-controlled motor, a speed source, or `reference`"
                        .into(),
                })
            }
        };
        let kv: DVector<f64> = vt.row(null[0]).transpose();
        if kv[ref_dof].abs() < 1e-12 {
            return Err(ModelError::Connectivity { field: "reference".into(), modes: 1 });
        }
        let mut kappa: Vec<f64> = kv.iter().map(|x| x / kv[ref_dof]).collect();
        // clean rounding of exact kinematic ratios (e.g. 0.25 from 0.24999999999999997)
        for k in kappa.iter_mut() {
            let r = (*k * 1e12).round() / 1e12;
            if (r - *k).abs() < 1e-13 {
                *k = r;
            }
        }
        for el in &elements {
            if let StiffnessLaw::Switched { switch, levels, faults } = &el.law {
                if levels.len() > 1 {
                    switches[*switch].active = true;
                }
                for f in faults {
                    switches[f.switch].active = true;
                }
            }
        }
        for s in switches.iter_mut() {
            s.kappa_coef = s.coef.iter().map(|&(d, c)| c * kappa[d]).sum();
        }
        // TE rates per nominal radian: "mesh" terms use the mesh angle rate
        for el in elements.iter_mut() {
            let mesh_rate = match &el.law {
                StiffnessLaw::Switched { switch, .. } => switches[*switch].kappa_coef,
                StiffnessLaw::Constant(_) => 0.0,
            };
            for t in el.te.iter_mut() {
                t.rate = resolve_te_rate(t, mesh_rate, &kappa);
            }
        }

        // machines
        let mut machines = vec![];
        let mut state = 2 * n_free;
        let w0 = profile.initial_speed();
        let j_rigid: f64 = dofs.iter().take(n_free).enumerate().map(|(d, x)| x.inertia * kappa[d] * kappa[d]).sum();
        for (node, s, f) in machines_raw {
            let dof = dof_of_node[node];
            check_range(&format!("{f}.pole_pairs"), s.pole_pairs as f64, 1.0, 1000.0)?;
            let params = PmsmParams {
                pole_pairs: s.pole_pairs as f64,
                rs: check_nonneg(&format!("{f}.rs"), s.rs)?,
                ld: check_positive(&format!("{f}.ld"), s.ld)?,
                lq: check_positive(&format!("{f}.lq"), s.lq)?,
                flux: check_positive(&format!("{f}.flux_linkage"), s.flux_linkage)?,
            };
            let leakage = check_range(&format!("{f}.leakage_inductance"), s.leakage_inductance, 0.0, s.ld.min(s.lq))?;
            if s.encoder_ppr == 0 {
                return Err(ModelError::InvalidParameter {
                    field: format!("{f}.encoder_ppr"),
                    value: 0.0,
                    allowed: ">= 1".into(),
                });
            }
            let drive = match &s.drive {
                Drive::VectorControl { speed, speed_kp, speed_ki, current_kp, current_ki, v_max } => {
                    let prof = SpeedProfile::from_spec(speed, &format!("{f}.drive.speed"))?;
                    // defaults: current loops at 2 pi 500 rad/s with pole-zero cancellation;
                    // speed loop at 2 pi 5 rad/s on the rigid-train inertia seen by the motor
                    let wc = TWO_PI * 500.0;
                    let kt = 1.5 * params.pole_pairs * params.flux;
                    let ws = TWO_PI * 5.0;
                    let jm = j_rigid / (kappa[dof] * kappa[dof]);
                    let kp_w = speed_kp.unwrap_or(ws * jm / kt);
                    let ki_w = speed_ki.unwrap_or(kp_w * ws / 4.0);
                    let (kp_d, kp_q) = match current_kp {
                        Some(k) => (*k, *k),
                        None => (wc * params.ld, wc * params.lq),
                    };
                    let (ki_d, ki_q) = match current_ki {
                        Some(k) => (*k, *k),
                        None => (wc * params.rs, wc * params.rs),
                    };
                    check_nonneg(&format!("{f}.drive.speed_kp"), kp_w)?;
                    check_nonneg(&format!("{f}.drive.speed_ki"), ki_w)?;
                    check_nonneg(&format!("{f}.drive.current_kp"), kp_d)?;
                    check_nonneg(&format!("{f}.drive.current_ki"), ki_d)?;
                    let vmax =
                        check_positive(&format!("{f}.drive.v_max"), v_max.unwrap_or(380.0 * (2.0f64 / 3.0).sqrt()))?;
                    MachineDrive::VectorControl {
                        profile: prof,
                        speed_kp: kp_w,
                        speed_ki: ki_w,
                        kp_d,
                        ki_d,
                        kp_q,
                        ki_q,
                        v_max: vmax,
                    }
                }
                Drive::TorqueSource { torque } => MachineDrive::TorqueSource {
                    torque: match torque {
                        Some(t) => check_range(&format!("{f}.drive.torque"), *t, -1e9, 1e9)?,
                        None => f64::NAN, // balanced below
                    },
                },
                Drive::ResistiveLoad { resistance, torque, power } => {
                    let w = w0 * kappa[dof];
                    let r = match (resistance, torque, power) {
                        (Some(r), None, None) => check_positive(&format!("{f}.drive.resistance"), *r)?,
                        (None, Some(t), None) => {
                            let t = check_positive(&format!("{f}.drive.torque"), *t)?;
                            params.resistance_for_torque(t, w)?
                        }
                        (None, None, Some(p)) => {
                            let p = check_positive(&format!("{f}.drive.power"), *p)?;
                            if w.abs() < 1e-9 {
                                return Err(ModelError::SteadyState {
                                    message: format!("{f}: power load at zero speed"),
                                });
                            }
                            params.resistance_for_torque(p / w.abs(), w)?
                        }
                        _ => {
                            return Err(ModelError::Parse {
                                field: format!("{f}.drive"),
                                message: "give exactly one of `resistance`, `torque`, `power`".into(),
                            })
                        }
                    };
                    MachineDrive::Resistive { resistance: r }
                }
            };
            let m = Machine { name: s.name.clone(), dof, params, drive, leakage, encoder_ppr: s.encoder_ppr, state };
            state += m.n_states();
            machines.push(m);
        }
        for (node, s, f) in engines_raw {
            let dof = dof_of_node[node];
            let gain = check_positive(&format!("{f}.gain"), s.gain)?;
            let dk = check_range(&format!("{f}.gain_deviation"), s.gain_deviation, -0.99, 10.0)?;
            let delay = check_range(&format!("{f}.delay"), s.delay, 0.0, 10.0)?;
            let tau_e = check_positive(&format!("{f}.time_constant"), s.time_constant)?;
            let friction = check_nonneg(&format!("{f}.friction"), s.friction)?;
            for (i, h) in s.pulsation.iter().enumerate() {
                check_range(&format!("{f}.pulsation[{i}][0]"), h[0], 0.0, 1e4)?;
                check_range(&format!("{f}.pulsation[{i}][1]"), h[1], -1e9, 1e9)?;
                check_range(&format!("{f}.pulsation[{i}][2]"), h[2], -1e6, 1e6)?;
            }
            let prof = SpeedProfile::from_spec(&s.speed, &format!("{f}.speed"))?;
            // governor default: speed loop at 2 pi 2 rad/s on the rigid-train inertia
            let ws = TWO_PI * 2.0;
            let jm = j_rigid / (kappa[dof] * kappa[dof]);
            let g = gain * (1.0 + dk);
            let kp = s.governor_kp.unwrap_or(ws * jm / g);
            let ki = s.governor_ki.unwrap_or(kp * ws / 4.0);
            check_nonneg(&format!("{f}.governor_kp"), kp)?;
            check_nonneg(&format!("{f}.governor_ki"), ki)?;
            let m = Machine {
                name: s.name.clone(),
                dof,
                params: PmsmParams { pole_pairs: 1.0, rs: 0.0, ld: 1.0, lq: 1.0, flux: 1.0 },
                drive: MachineDrive::Engine {
                    profile: prof,
                    gain: g,
                    delay,
                    time_constant: tau_e,
                    kp,
                    ki,
                    friction,
                    pulsation: s.pulsation.clone(),
                },
                leakage: 0.0,
                encoder_ppr: 5000,
                state,
            };
            state += m.n_states();
            machines.push(m);
        }
        if dofs.iter().take(n_free).count() == 0 {
            return Err(ModelError::Parse { field: "components".into(), message: "no free DOF".into() });
        }
        let torques = torques_raw
            .into_iter()
            .map(|(name, n, mean, harmonics)| TorqueInput { name, dof: dof_of_node[n], mean, harmonics })
            .collect();
        let drags =
            drags_raw.into_iter().map(|(name, n, model)| DragInput { name, dof: dof_of_node[n], model }).collect();
        let stages = stages_raw
            .into_iter()
            .map(|(name, sun, carrier, planets, teeth, fr, p)| {
                let (s_d, c_d) = (dof_of_node[sun], dof_of_node[carrier]);
                let is_spur = teeth.2 == 0;
                let mesh_rate =
                    if is_spur { teeth.0 as f64 * kappa[s_d].abs() } else { teeth.2 as f64 * kappa[c_d].abs() };
                let fault_rates = fr
                    .into_iter()
                    .map(|(g, teeth_g)| {
                        // windows per nominal radian: mesh rate / teeth of the faulty gear,
                        // times P planets passing an annulus or sun tooth
                        let per = mesh_rate / teeth_g;
                        let mult = match g.as_str() {
                            "annulus" | "ring" | "sun" => p as f64,
                            _ => 1.0,
                        };
                        (g, per * mult)
                    })
                    .collect();
                StageInfo {
                    name,
                    kind: if is_spur { "spur" } else { "planetary" },
                    sun: s_d,
                    carrier: c_d,
                    planets: planets.iter().map(|&p| dof_of_node[p]).collect(),
                    teeth,
                    mesh_rate,
                    fault_rates,
                }
            })
            .collect();
        let mut sys = System {
            name: spec.name.clone(),
            dofs,
            n_free,
            elements,
            switches,
            machines,
            torques,
            drags,
            stages,
            ports,
            kappa,
            reference: ref_dof,
            profile,
            n_states: state,
            components,
        };
        sys.balance_torque_sources()?;
        Ok(sys)
    }

    /// Torque sources given as `null` balance the rigid-mode load at the operating point.
    fn balance_torque_sources(&mut self) -> Result<(), ModelError> {
        let open: Vec<usize> = self
            .machines
            .iter()
            .enumerate()
            .filter(|(_, m)| matches!(m.drive, MachineDrive::TorqueSource { torque } if torque.is_nan()))
            .map(|(i, _)| i)
            .collect();
        if open.is_empty() {
            return Ok(());
        }
        if open.len() > 1 {
            return Err(ModelError::SteadyState { message: "more than one torque source to balance".into() });
        }
        let mut tmp = self.clone();
        if let MachineDrive::TorqueSource { torque } = &mut tmp.machines[open[0]].drive {
            *torque = 0.0;
        }
        let gen = tmp.rigid_load_power_coefficient();
        let d = self.machines[open[0]].dof;
        if let MachineDrive::TorqueSource { torque } = &mut self.machines[open[0]].drive {
            *torque = -gen / self.kappa[d];
        }
        Ok(())
    }

    /// `sum kappa_i T_i` of all external torques except speed-controlled motors, at the steady
    /// operating point (rigid rotation at the initial nominal speed).
    #[must_use]
    pub fn rigid_load_power_coefficient(&self) -> f64 {
        let w0 = self.profile.initial_speed();
        let mut s = 0.0;
        for m in &self.machines {
            let w = w0 * self.kappa[m.dof];
            let t = match m.drive {
                MachineDrive::Resistive { resistance } => m.params.resistive_steady_torque(resistance, w),
                MachineDrive::TorqueSource { torque } => torque,
                MachineDrive::VectorControl { .. } | MachineDrive::Engine { .. } => 0.0,
            };
            s += self.kappa[m.dof] * t;
        }
        for d in &self.drags {
            s -= self.kappa[d.dof] * d.model.torque(w0 * self.kappa[d.dof]);
        }
        for t in &self.torques {
            s += self.kappa[t.dof] * t.mean;
        }
        s
    }

    /// Index of a DOF by port name.
    pub fn port(&self, name: &str, field: &str) -> Result<usize, ModelError> {
        self.ports.get(name).copied().ok_or_else(|| ModelError::UnknownComponent {
            field: field.to_string(),
            name: name.to_string(),
            known: self.ports.keys().cloned().collect::<Vec<_>>().join(", "),
        })
    }

    /// Diagonal mass matrix of the free DOFs.
    #[must_use]
    pub fn mass(&self) -> DVector<f64> {
        DVector::from_iterator(self.n_free, self.dofs.iter().take(self.n_free).map(|d| d.inertia))
    }

    /// Stiffness matrix of the free DOFs with each element at its mean stiffness (prescribed
    /// DOFs held fixed).
    #[must_use]
    pub fn mean_stiffness(&self) -> DMatrix<f64> {
        let n = self.n_free;
        let mut k = DMatrix::zeros(n, n);
        for e in &self.elements {
            for &(i, ai) in &e.row {
                for &(j, aj) in &e.row {
                    if i < n && j < n {
                        k[(i, j)] += e.mean_k * ai * aj;
                    }
                }
            }
        }
        k
    }

    /// Stiffness matrix of the free DOFs with the given element stiffnesses.
    #[must_use]
    pub fn stiffness_with(&self, kel: &[f64]) -> DMatrix<f64> {
        let n = self.n_free;
        let mut k = DMatrix::zeros(n, n);
        for (e, &ke) in self.elements.iter().zip(kel) {
            for &(i, ai) in &e.row {
                for &(j, aj) in &e.row {
                    if i < n && j < n {
                        k[(i, j)] += ke * ai * aj;
                    }
                }
            }
        }
        k
    }

    /// Mesh frequency (Hz) of each gear stage at the initial nominal speed.
    #[must_use]
    pub fn mesh_frequencies_hz(&self) -> Vec<(String, f64)> {
        let w = self.profile.initial_speed().abs();
        self.stages.iter().map(|s| (s.name.clone(), s.mesh_rate * w / TWO_PI)).collect()
    }

    /// Tooth-fault frequencies (Hz) of every gear of every stage at the initial nominal speed:
    /// `(stage, gear, Hz)`. Planetary (fixed annulus): annulus `P f_c`, sun `P (f_s - f_c)`,
    /// planet `f_p` (once per planet revolution relative to the carrier, for each of its two
    /// meshes); spur: once per revolution of the pinion or wheel.
    #[must_use]
    pub fn fault_frequencies_hz(&self) -> Vec<(String, String, f64)> {
        let w = self.profile.initial_speed().abs();
        let mut v = vec![];
        for s in &self.stages {
            let f_mesh = s.mesh_rate * w / TWO_PI;
            let p = s.planets.len() as f64;
            let (a, b, c) = s.teeth;
            if s.kind == "planetary" {
                v.push((s.name.clone(), "annulus".to_string(), p * f_mesh / c as f64));
                v.push((s.name.clone(), "sun".to_string(), p * f_mesh / a as f64));
                v.push((s.name.clone(), "planet".to_string(), f_mesh / b as f64));
            } else {
                v.push((s.name.clone(), "pinion".to_string(), f_mesh / a as f64));
                v.push((s.name.clone(), "wheel".to_string(), f_mesh / b as f64));
            }
        }
        v
    }

    /// The fault frequency (Hz) of each stage: its modelled fault's, else the annulus (planetary)
    /// or wheel (spur) tooth frequency.
    #[must_use]
    pub fn stage_fault_frequency_hz(&self) -> Vec<(String, f64)> {
        let w = self.profile.initial_speed().abs();
        let all = self.fault_frequencies_hz();
        self.stages
            .iter()
            .map(|s| {
                let f = match s.fault_rates.first() {
                    Some((_, r)) => r * w / TWO_PI,
                    None => all
                        .iter()
                        .find(|x| x.0 == s.name && (x.1 == "annulus" || x.1 == "wheel"))
                        .map(|x| x.2)
                        .unwrap_or(f64::NAN),
                };
                (s.name.clone(), f)
            })
            .collect()
    }
}

/// Which rotation a transmission-error term follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TeRotation {
    /// the mesh angle (harmonic 1 = once per mesh cycle)
    Mesh,
    /// a gear's rotation: planetary sun and planet relative to the carrier, carrier absolute;
    /// spur pinion and wheel absolute
    Gear,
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

fn resolve_te_rate(t: &TeTerm, mesh_rate: f64, kappa: &[f64]) -> f64 {
    let rot = match t.rotation {
        TeRotation::Mesh => mesh_rate.abs(),
        TeRotation::Gear => t.angle.iter().map(|&(d, c)| c * kappa[d]).sum::<f64>().abs(),
    };
    t.harmonic * rot
}
