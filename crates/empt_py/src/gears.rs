//! Bindings for empt_core::gears (mesh stiffness from gear geometry): conversion only.
use crate::errors::to_py;
use empt_core::error::{EmptError, ModelError};
use empt_core::gears::{self, Pair};
use empt_core::spec::{GearGeometry, ToothDamage};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn bad(field: &str, e: serde_json::Error) -> EmptError {
    ModelError::Parse { field: field.to_string(), message: e.to_string() }.into()
}

/// Mesh stiffness of a gear pair from its geometry (JSON of `GearGeometry`) over `cycles`
/// mesh cycles; `damage` (JSON of `ToothDamage`) on gear `damage_gear` (0 pinion, 1 wheel).
#[pyfunction]
#[pyo3(signature = (geometry_json, teeth_pinion, teeth_wheel, internal, damage_json=None, damage_gear=0, cycles=None))]
fn gear_mesh_stiffness<'py>(
    py: Python<'py>,
    geometry_json: &str,
    teeth_pinion: u32,
    teeth_wheel: u32,
    internal: bool,
    damage_json: Option<&str>,
    damage_gear: usize,
    cycles: Option<u32>,
) -> PyResult<Bound<'py, PyDict>> {
    let go = || -> Result<_, EmptError> {
        let g: GearGeometry = serde_json::from_str(geometry_json).map_err(|e| bad("geometry", e))?;
        let pair = Pair::new(&g, teeth_pinion, teeth_wheel, internal, "geometry")?;
        let damage: Option<ToothDamage> =
            damage_json.map(|d| serde_json::from_str(d).map_err(|e| bad("fault", e))).transpose()?;
        if damage_gear > 1 {
            return Err(ModelError::InvalidParameter {
                field: "fault.gear".into(),
                value: damage_gear as f64,
                allowed: "0 (pinion) or 1 (wheel)".into(),
            }
            .into());
        }
        if let Some(d) = &damage {
            gears::fault::check(d, &pair.gears[damage_gear], pair.width, "fault")?;
        }
        let n = cycles.unwrap_or(if damage.is_some() { pair.contact_ratio().ceil() as u32 } else { 1 });
        if n == 0 || n > 1000 {
            return Err(ModelError::InvalidParameter {
                field: "cycles".into(),
                value: n as f64,
                allowed: "integer in [1, 1000]".into(),
            }
            .into());
        }
        let out = gears::mesh_stiffness(&pair, damage.as_ref().map(|d| (damage_gear, d)), n);
        // the terms of one healthy pair at the pitch point, for reports
        let s_pitch = {
            let g1 = &pair.gears[0];
            (g1.r * g1.r - g1.rb * g1.rb).sqrt() - pair.l_start
        };
        let c = gears::pair_compliance(&pair, s_pitch.clamp(0.0, pair.path()), None);
        Ok((out, c, pair))
    };
    let (out, c, pair) = go().map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("angle", out.angle.into_pyarray(py))?;
    d.set_item("stiffness", out.stiffness.into_pyarray(py))?;
    d.set_item("healthy", out.healthy.into_pyarray(py))?;
    d.set_item("contact_ratio", out.contact_ratio)?;
    d.set_item("mesh_period", out.mesh_period)?;
    d.set_item("zones", out.zones.iter().map(|z| (z.start, z.end, z.pairs)).collect::<Vec<_>>())?;
    let t = PyDict::new(py);
    t.set_item("hertz", 1.0 / c.hertz)?;
    t.set_item("bending", (1.0 / c.bending[0], 1.0 / c.bending[1]))?;
    t.set_item("shear", (1.0 / c.shear[0], 1.0 / c.shear[1]))?;
    t.set_item("axial", (1.0 / c.axial[0], 1.0 / c.axial[1]))?;
    t.set_item("foundation", (1.0 / c.foundation[0], 1.0 / c.foundation[1]))?;
    t.set_item("pair", 1.0 / c.total())?;
    d.set_item("pitch_point_terms", t)?;
    d.set_item("base_radius", (pair.gears[0].rb, pair.gears[1].rb))?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(gear_mesh_stiffness, m)?)?;
    Ok(())
}
