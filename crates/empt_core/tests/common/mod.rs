//! Test fixtures: models with their analytic answers.
#![allow(dead_code)]
use empt_core::model::System;
use empt_core::spec::ModelSpec;
use serde_json::{json, Value};

/// The thesis testbed (Fig 5.8, Tables 5.1-5.4, MODEL.md §2) at a speed (rpm) and load (N.m).
pub fn testbed_json(rpm: f64, torque: f64, fault: Option<Value>) -> Value {
    let pmsm = |name: &str, drive: Value| {
        json!({"type": "pmsm", "name": name, "pole_pairs": 2, "rs": 1.28, "ld": 0.039, "lq": 0.1604,
               "flux_linkage": 0.66, "inertia": 0.013, "drive": drive})
    };
    let mesh = json!({"stiffness": {"kind": "rectangular", "k_min": 1.4e8, "k_max": 2e8, "contact_ratio": 1.6}});
    let stage = |name: &str, faults: Value| {
        json!({"type": "planetary", "name": name, "planets": 4, "teeth_sun": 28, "teeth_planet": 28,
               "teeth_ring": 84, "base_radius_sun": 25.87e-3, "base_radius_planet": 25.87e-3,
               "base_radius_carrier": 51.74e-3, "inertia_sun": 2.25e-4, "inertia_planet": 2.25e-4,
               "inertia_carrier": 1.32e-2, "planet_mass": 0.576, "sun_mesh": mesh, "ring_mesh": mesh,
               "faults": faults})
    };
    let faults2 = match fault {
        Some(f) => json!([f]),
        None => json!([]),
    };
    json!({"name": "testbed", "components": [
        pmsm("motor", json!({"kind": "vector_control", "speed": {"kind": "constant", "rpm": rpm}})),
        {"type": "coupling", "name": "coupling1", "between": ["motor", "stage1.sun"], "stiffness": 1290.0, "inertia": 8.7e-4},
        stage("stage1", json!([])),
        stage("stage2", faults2),
        {"type": "rigid", "name": "spline", "between": ["stage1.carrier", "stage2.carrier"]},
        {"type": "coupling", "name": "coupling2", "between": ["stage2.sun", "generator"], "stiffness": 54000.0, "inertia": 8.8e-3},
        pmsm("generator", json!({"kind": "resistive_load", "torque": torque})),
    ]})
}

pub fn build(v: &Value) -> System {
    let spec = ModelSpec::from_json(&v.to_string()).expect("spec parses");
    System::build(&spec).expect("model builds")
}

pub fn annulus_crack() -> Value {
    json!({"gear": "annulus", "tooth": 0, "stiffness_drop": 2e7})
}
