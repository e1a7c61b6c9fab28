use empt_core::integrate::{simulate, Method, SimOptions};
use empt_core::model::System;
use empt_core::spec::ModelSpec;
use serde_json::json;
#[allow(dead_code)]
#[path = "../tests/common/mod.rs"]
mod common;
fn main() {
    let fault = json!({"gear": "annulus", "tooth": 0, "stiffness_drop": 2e7});
    let spec = ModelSpec::from_json(&common::testbed_json(600.0, 12.1, Some(fault)).to_string()).unwrap();
    let sys = System::build(&spec).unwrap();
    let args: Vec<String> = std::env::args().collect();
    let fs: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(50_000.0);
    let d: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(6.0);
    let ch: Vec<String> = if fs > 10_000.0 { vec!["generator.i_abc".into(), "generator.encoder".into()] } else { vec!["generator.speed".into()] };
    let opts = SimOptions { duration: d, fs, method: Method::Exponential, rtol: 1e-3, settle: 0.0, channels: Some(ch), ..Default::default() };
    let reps: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(3);
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        let out = simulate(&sys, &opts, &mut |_| true).unwrap();
        eprintln!("{:.1} ms steps {}", t0.elapsed().as_secs_f64() * 1e3, out.stats.steps);
    }
}
