//! Planetary stage with fixed annulus and P planets (3.1-3.5): ports `s.sun`, `s.carrier`,
//! `s.planet1` .. `s.planetP`; a sun-planet and a ring-planet mesh per planet, each on its own
//! mesh-angle switch, phased by the planet angles and the sun-ring phase (docs/model.md §1,
//! "Planetary stage" and "Mesh phasing").

use super::mesh::{check_teeth, check_tooth, fault_drops, fault_window, mesh_element, MeshLevels};
use super::Assemble;
use crate::error::{check_inertia, check_positive, check_range, ModelError};
use crate::spec::PlanetarySpec;
use crate::system::builder::{Builder, RawStage};
use crate::system::{GearRole, StageKind};
use std::f64::consts::PI;

const TWO_PI: f64 = 2.0 * PI;

impl Assemble for PlanetarySpec {
    fn type_name(&self) -> &'static str {
        "planetary"
    }

    fn add_ports(&self, b: &mut Builder, f: &str) -> Result<(), ModelError> {
        let s = self;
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
        let js = check_inertia(&format!("{f}.inertia_sun"), s.inertia_sun, false)?;
        let jp = check_inertia(&format!("{f}.inertia_planet"), s.inertia_planet, false)?;
        let jc = check_inertia(&format!("{f}.inertia_carrier"), s.inertia_carrier, false)?;
        let mp = check_inertia(&format!("{f}.planet_mass"), s.planet_mass, true)?;
        check_range(&format!("{f}.sun_ring_phase"), s.sun_ring_phase, -1e3, 1e3)?;
        let sun_mesh = MeshLevels::check(&s.sun_mesh, &format!("{f}.sun_mesh"), (s.teeth_sun, s.teeth_planet, false))?;
        let ring_mesh =
            MeshLevels::check(&s.ring_mesh, &format!("{f}.ring_mesh"), (s.teeth_planet, s.teeth_ring, true))?;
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
        let planets: Vec<usize> = (0..p).map(|i| b.node(format!("{}.planet{}", s.name, i + 1), jp)).collect();
        let gamma = TWO_PI * s.sun_ring_phase;
        let mut fault_gears = vec![];
        for i in 0..p as usize {
            // (3.3b,c): d_sp = r_bs th_s + r_bp th_p - r_bc th_c ; d_ap = -r_bp th_p - r_bc th_c
            let sw_sun = sun_mesh.switch(
                b,
                format!("{}.sun_planet{}", s.name, i + 1),
                vec![(sun, ns), (carrier, -ns)],
                -ns * psi[i],
            );
            let sw_ring = ring_mesh.switch(
                b,
                format!("{}.ring_planet{}", s.name, i + 1),
                vec![(carrier, na)],
                na * psi[i] + gamma,
            );
            let mut sun_faults = vec![];
            let mut ring_faults = vec![];
            for (fi, fault) in s.faults.iter().enumerate() {
                let ff = format!("{f}.faults[{fi}]");
                // window switches: the mesh angle divided by the faulty gear's tooth count, so
                // the window is one tooth's contact (eps mesh cycles)
                let gear = GearRole::parse_planetary(&fault.gear, &ff)?;
                let (teeth, targets): (f64, Vec<(bool, f64)>) = match gear {
                    GearRole::Annulus => (na, vec![(false, 0.0)]),
                    GearRole::Sun => (ns, vec![(true, 0.0)]),
                    _ => {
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
                };
                check_tooth(fault, &ff, teeth)?;
                for (on_sun, shift) in targets {
                    let (mesh_sw, eps) =
                        if on_sun { (sw_sun, sun_mesh.contact_ratio) } else { (sw_ring, ring_mesh.contact_ratio) };
                    // the damaged gear in the pair: sun mesh (sun, planet), ring mesh (planet, annulus)
                    let gear_index = match gear {
                        GearRole::Sun => 0,
                        GearRole::Annulus => 1,
                        _ => usize::from(on_sun),
                    };
                    let drops = fault_drops(fault, &ff, if on_sun { &sun_mesh } else { &ring_mesh }, gear_index)?;
                    let name = format!("{}.fault{}.planet{}", s.name, fi, i + 1);
                    let fd = fault_window(b, name, mesh_sw, teeth, fault.tooth, shift, eps, drops);
                    if on_sun {
                        sun_faults.push(fd)
                    } else {
                        ring_faults.push(fd)
                    }
                }
                if i == 0 {
                    fault_gears.push((gear, teeth));
                }
            }
            for (is_sun, mesh, levels, swi, faults) in [
                (true, &s.sun_mesh, &sun_mesh, sw_sun, sun_faults),
                (false, &s.ring_mesh, &ring_mesh, sw_ring, ring_faults),
            ] {
                let row = if is_sun {
                    vec![(sun, rbs), (planets[i], rbp), (carrier, -rbc)]
                } else {
                    vec![(planets[i], -rbp), (carrier, -rbc)]
                };
                let which = if is_sun { "sun" } else { "ring" };
                let el = mesh_element(
                    format!("{}.{which}_planet{}", s.name, i + 1),
                    &s.name,
                    mesh,
                    &format!("{f}.{which}_mesh"),
                    levels,
                    levels.law(swi, faults),
                    row,
                    &[
                        ("sun", vec![(sun, 1.0), (carrier, -1.0)]),
                        ("planet", vec![(planets[i], 1.0), (carrier, -1.0)]),
                        ("carrier", vec![(carrier, 1.0)]),
                    ],
                    None,
                )?;
                b.element(el);
            }
        }
        b.stage(RawStage {
            name: s.name.clone(),
            kind: StageKind::Planetary,
            first: sun,
            second: carrier,
            planets,
            teeth: (s.teeth_sun, s.teeth_planet, s.teeth_ring),
            fault_gears,
        });
        Ok(())
    }
}
