//! The exponential method alone on the cracked testbed, for profilers (`perf`, `valgrind
//! --tool=callgrind`): `cargo run --release -p empt_core --example expo_profile -- FS DURATION
//! REPEATS` (defaults 50000 6 3; `EMPT_METHOD=dopri5` for DOPRI5, `EMPT_CHANNELS=a,b` for other
//! channels, `EMPT_SPEC=model.json` for another model than the testbed). Prints the wall time, the
//! steps and a checksum of the recorded values.
use empt_core::integrate::{simulate, Method, SimOptions};
use empt_core::model::System;
use empt_core::spec::ModelSpec;
use serde_json::json;
#[allow(dead_code)]
#[path = "../tests/common/mod.rs"]
mod common;
fn main() {
    let fault = json!({"gear": "annulus", "tooth": 0, "stiffness_drop": 2e7});
    let text = match std::env::var("EMPT_SPEC") {
        Ok(path) => std::fs::read_to_string(path).unwrap(),
        Err(_) => common::testbed_json(600.0, 12.1, Some(fault)).to_string(),
    };
    let spec = ModelSpec::from_json(&text).unwrap();
    let sys = System::build(&spec).unwrap();
    let args: Vec<String> = std::env::args().collect();
    let fs: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(50_000.0);
    let d: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(6.0);
    let ch: Vec<String> = match std::env::var("EMPT_CHANNELS") {
        Ok(c) => c.split(',').map(String::from).collect(),
        Err(_) if fs > 10_000.0 => vec!["generator.i_abc".into(), "generator.encoder".into()],
        Err(_) => vec!["generator.speed".into()],
    };
    let method = match std::env::var("EMPT_METHOD").as_deref() {
        Ok("dopri5") => Method::Dopri5,
        _ => Method::Exponential,
    };
    let opts =
        SimOptions { duration: d, fs, method, rtol: 1e-3, settle: 0.0, channels: Some(ch), ..Default::default() };
    let reps: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(3);
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        let out = simulate(&sys, &opts, &mut |_| true).unwrap();
        // a checksum of every recorded value's bits: two builds that integrate the same way print
        // the same one
        let sum = out
            .channels
            .iter()
            .flat_map(|c| c.data.iter())
            .fold(0u64, |h, v| (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3));
        eprintln!(
            "{:.1} ms steps {} short {} decompositions {} checksum {sum:016x}",
            t0.elapsed().as_secs_f64() * 1e3,
            out.stats.steps,
            out.stats.short_steps,
            out.stats.jacobians
        );
    }
}
