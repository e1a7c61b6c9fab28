//! Test fixtures: models with their analytic answers.
#![allow(dead_code)]
use empt_core::model::System;
use empt_core::spec::ModelSpec;
use serde_json::{json, Value};

/// The shipped testbed description, the one place its numbers live (also read by
/// `empt.testbed()`): Fig 5.8, Tables 5.1-5.4 with the conventions of docs/model.md.
pub const TESTBED_TOML: &str = include_str!("../../../../python/empt/data/testbed.toml");

/// The thesis testbed of `TESTBED_TOML` at a motor speed (rpm) and load torque (N.m), with an
/// optional fault on stage 2.
pub fn testbed_json(rpm: f64, torque: f64, fault: Option<Value>) -> Value {
    let doc: Value = toml::from_str(TESTBED_TOML).expect("testbed.toml parses");
    let mut components = doc["components"].clone();
    for c in components.as_array_mut().expect("components is a list") {
        match c["name"].as_str() {
            Some("motor") => c["drive"]["speed"] = json!({"kind": "constant", "rpm": rpm}),
            Some("generator") => c["drive"] = json!({"kind": "resistive_load", "torque": torque}),
            Some("stage2") => {
                if let Some(f) = &fault {
                    c["faults"] = json!([f]);
                }
            }
            _ => {}
        }
    }
    json!({"name": doc["name"], "components": components})
}

pub fn build(v: &Value) -> System {
    let spec = ModelSpec::from_json(&v.to_string()).expect("spec parses");
    System::build(&spec).expect("model builds")
}

pub fn annulus_crack() -> Value {
    json!({"gear": "annulus", "tooth": 0, "stiffness_drop": 2e7})
}
