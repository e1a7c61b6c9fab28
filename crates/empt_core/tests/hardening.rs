//! Hardening: no hang, abort or panic under bad input (issue 14). Each example found by probing
//! the Python API is a regression test here, at the core; `proptest` generators over the spec
//! parser, the assembly, a short run and the signal functions assert that every input gives a
//! result or a typed error. `PROPTEST_CASES=20000 cargo test --release -p empt_core --test
//! hardening` is the long-running mode of the same generators (docs/api.md, "Robustness").
mod common;

use common::{annulus_crack, testbed_json};
use empt_core::error::{EmptError, IntegrationError, ModelError, SignalError};
use empt_core::integrate::{simulate, Method, SimOptions};
use empt_core::model::System;
use empt_core::signal::order::OrderResampler;
use empt_core::signal::{AmplitudeSpectrum, Current, Line, ResidualConfig, ResonanceResidual};
use empt_core::spec::ModelSpec;
use proptest::prelude::*;
use serde_json::{json, Value};
use std::f64::consts::PI;
use std::time::Instant;

fn system(v: &Value) -> Result<System, EmptError> {
    let spec = ModelSpec::from_json(&v.to_string())?;
    Ok(System::build(&spec)?)
}

fn with_component(mut v: Value, name: &str, key: &str, value: Value) -> Value {
    for c in v["components"].as_array_mut().unwrap() {
        if c["name"] == name {
            c[key] = value.clone();
        }
    }
    v
}

fn short(duration: f64, fs: f64) -> SimOptions {
    SimOptions { duration, fs, channels: Some(vec!["generator.i_q".into()]), ..Default::default() }
}

// ---------------------------------------------------------------- runs that never ended

#[test]
fn a_stiff_coupling_spends_the_step_budget_and_names_the_state() {
    // coupling2 at 1e20 N.m/rad: a 1e10 rad/s mode; the run used to step at ~1e-11 s forever
    let v = with_component(testbed_json(600.0, 12.1, None), "coupling2", "stiffness", json!(1e20));
    let sys = system(&v).unwrap();
    let t0 = Instant::now();
    let e = simulate(&sys, &short(0.02, 5000.0), &mut |_| true).unwrap_err();
    match e {
        EmptError::Integration(IntegrationError::StepBudget { t, steps, max_steps, state, .. }) => {
            assert_eq!(steps, max_steps);
            assert_eq!(max_steps, short(0.02, 5000.0).default_max_steps());
            assert!((0.0..0.02).contains(&t), "{t}");
            // the fast mode lives between stage2.sun and the generator across coupling2
            assert!(state.contains("generator") || state.contains("stage2") || state.contains("coupling2"), "{state}");
        }
        other => panic!("expected StepBudget, got {other}"),
    }
    // (the budget is 2e5 steps here; a loose bound on the wall time, not a benchmark)
    assert!(t0.elapsed().as_secs_f64() < 60.0);
}

#[test]
fn a_vanishing_load_torque_is_refused_with_its_range() {
    // torque 1e-300 N.m needs a 1e12 ohm load: an open circuit with a 4e-14 s time constant
    let v = testbed_json(600.0, 1e-300, None);
    match system(&v).unwrap_err() {
        EmptError::Model(ModelError::InvalidParameter { field, allowed, .. }) => {
            assert_eq!(field, "components[6].drive.torque");
            assert!(allowed.contains("ohm"), "{allowed}");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_fixed_step_run_longer_than_the_budget_is_refused_before_it_starts() {
    let sys = system(&testbed_json(600.0, 12.1, None)).unwrap();
    let o = SimOptions { method: Method::GAlpha { rho_inf: 0.9 }, dt: Some(1e-12), ..short(0.02, 5000.0) };
    let t0 = Instant::now();
    match simulate(&sys, &o, &mut |_| true).unwrap_err() {
        EmptError::Integration(IntegrationError::InvalidOption { field, .. }) => assert_eq!(field, "dt"),
        other => panic!("{other}"),
    }
    assert!(t0.elapsed().as_secs_f64() < 5.0);
}

#[test]
fn progress_is_called_on_the_wall_clock_so_a_run_can_be_cancelled() {
    // a run that advances slowly in simulated time: the callback still comes every 50 ms
    let v = with_component(testbed_json(600.0, 12.1, None), "coupling2", "stiffness", json!(1e16));
    let sys = system(&v).unwrap();
    let t0 = Instant::now();
    let mut calls = 0;
    let e = simulate(&sys, &short(0.02, 5000.0), &mut |_| {
        calls += 1;
        calls < 3
    })
    .unwrap_err();
    assert!(matches!(e, EmptError::Integration(IntegrationError::Cancelled { .. })), "{e}");
    assert!(t0.elapsed().as_secs_f64() < 30.0);
}

#[test]
fn an_explicit_step_budget_is_honoured() {
    let sys = system(&testbed_json(600.0, 12.1, Some(annulus_crack()))).unwrap();
    let o = SimOptions { max_steps: Some(50), ..short(0.01, 5000.0) };
    match simulate(&sys, &o, &mut |_| true).unwrap_err() {
        EmptError::Integration(IntegrationError::StepBudget { steps: 50, max_steps: 50, .. }) => {}
        other => panic!("{other}"),
    }
    let o = SimOptions { max_steps: Some(0), ..short(0.01, 5000.0) };
    assert!(matches!(
        simulate(&sys, &o, &mut |_| true),
        Err(EmptError::Integration(IntegrationError::InvalidOption { .. }))
    ));
}

// ---------------------------------------------------------------- allocations that aborted

#[test]
fn an_output_that_cannot_fit_is_a_typed_error_before_allocating() {
    // 1e5 s at 19 kHz of i_abc: 45.6 GB; it used to abort the process
    let sys = system(&testbed_json(600.0, 12.1, None)).unwrap();
    let o =
        SimOptions { duration: 1e5, fs: 19000.0, channels: Some(vec!["generator.i_abc".into()]), ..Default::default() };
    match simulate(&sys, &o, &mut |_| true).unwrap_err() {
        EmptError::Integration(IntegrationError::TooLarge(m)) => {
            assert!(m.bytes > 4.5e10, "{}", m.bytes);
            assert!(m.advice.contains("fewer channels"), "{}", m.advice);
        }
        other => panic!("{other}"),
    }
}

/// A 10 rev/s shaft for `revs` revolutions at `fs`, and a current with one order-21 line.
fn record(fs: f64, revs: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = (revs / 10.0 * fs) as usize;
    let angle: Vec<f64> = (0..n).map(|i| 2.0 * PI * 10.0 * i as f64 / fs).collect();
    let q: Vec<f64> = angle.iter().map(|a| 1.0 + 1e-3 * (21.0 * a).cos()).collect();
    (angle, vec![0.0; n], q)
}

fn residual(cfg: ResidualConfig, angle: &[f64], d: &[f64], q: &[f64]) -> Result<(), EmptError> {
    ResonanceResidual::new(cfg)?.run(Current::Dq { d, q }, angle).map(|_| ())
}

#[test]
fn detection_settings_out_of_range_are_typed_errors_and_return_at_once() {
    let (angle, d, q) = record(5000.0, 20.0);
    let base = || {
        let mut c = ResidualConfig::new(5000.0, Line::Order(21.0));
        c.band = empt_core::signal::Band::Hz { lo: 100.0, hi: 200.0 };
        c
    };
    assert!(residual(base(), &angle, &d, &q).is_ok());
    let cases: Vec<(&str, ResidualConfig)> = vec![
        ("n_mesh_harmonics", ResidualConfig { n_mesh_harmonics: 1_000_000_000_000, ..base() }),
        ("zero_width", ResidualConfig { zero_width: usize::MAX, ..base() }),
        ("samples_per_rev", ResidualConfig { samples_per_rev: Some(1 << 62), ..base() }),
        ("samples_per_rev", ResidualConfig { samples_per_rev: Some(1_000_000_000), ..base() }),
        ("n_sidebands", ResidualConfig { n_sidebands: 1_000_000_000, ..base() }),
        ("mesh_frequency_hz", ResidualConfig { mesh: Line::Hz(1e-9), ..base() }),
        ("mesh_order", ResidualConfig { mesh: Line::Order(1e-12), ..base() }),
        ("nominal_speed_hz", ResidualConfig { nominal_speed_hz: Some(1e9), ..base() }),
        ("fs", ResidualConfig { fs: 1e12, ..base() }),
        ("fault_order", ResidualConfig { fault: Some(Line::Order(1e-12)), ..base() }),
    ];
    for (field, cfg) in cases {
        let t0 = Instant::now();
        match residual(cfg, &angle, &d, &q) {
            Err(EmptError::Signal(SignalError::InvalidParameter { field: f, .. })) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{field}");
    }
}

#[test]
fn an_angle_ending_far_away_is_a_typed_error() {
    // an angle record ending in 1e300 rad: "capacity overflow" panic before
    let (mut angle, _, q) = record(5000.0, 20.0);
    *angle.last_mut().unwrap() = 1e300;
    let rs = OrderResampler::new();
    match rs.plan_grid(&angle, 5000.0, None, None) {
        Err(SignalError::TooLarge(_)) | Err(SignalError::InvalidParameter { .. }) => {}
        other => panic!("{other:?}"),
    }
    let cfg = ResidualConfig::new(5000.0, Line::Order(21.0));
    assert!(residual(cfg, &angle, &vec![0.0; q.len()], &q).is_err());
}

#[test]
fn a_spectrum_that_cannot_fit_is_a_typed_error() {
    assert!(matches!(AmplitudeSpectrum::new(usize::MAX / 2), Err(SignalError::TooLarge(_))));
}

// ---------------------------------------------------------------- generators

/// A finite or not-so-finite number of any magnitude.
fn wild_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-1.0),
        Just(1e-300),
        Just(1e300),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        -1e12..1e12f64,
        (-300i32..300).prop_map(|e| 10f64.powi(e)),
    ]
}

/// A JSON value of a wrong or extreme kind for any field.
fn wild_json() -> impl Strategy<Value = Value> {
    prop_oneof![
        wild_f64().prop_map(|x| json!(x)),
        Just(json!("long")),
        Just(json!(null)),
        Just(json!([])),
        Just(json!({})),
        Just(json!(-3)),
        Just(json!(u64::MAX)),
        Just(json!(true)),
    ]
}

/// Paths to every scalar of the testbed description (component index, key path).
fn scalar_paths(v: &Value) -> Vec<(usize, Vec<String>)> {
    fn walk(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    path.push(k.clone());
                    walk(x, path, out);
                    path.pop();
                }
            }
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    path.push(i.to_string());
                    walk(x, path, out);
                    path.pop();
                }
            }
            _ => out.push(path.clone()),
        }
    }
    let mut out = vec![];
    for (i, c) in v["components"].as_array().unwrap().iter().enumerate() {
        let mut paths = vec![];
        walk(c, &mut vec![], &mut paths);
        out.extend(paths.into_iter().map(|p| (i, p)));
    }
    out
}

fn set_path(v: &mut Value, comp: usize, path: &[String], x: Value) {
    let mut cur = &mut v["components"][comp];
    for k in path {
        cur = match k.parse::<usize>() {
            Ok(i) if cur.is_array() => &mut cur[i],
            _ => &mut cur[k.as_str()],
        };
    }
    *cur = x;
}

fn faulty() -> Value {
    testbed_json(600.0, 12.1, Some(annulus_crack()))
}

/// 48 cases per generator, or `PROPTEST_CASES` (the long mode): the explicit count of a
/// `ProptestConfig` would otherwise override the variable.
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    /// Any scalar of the testbed replaced by any value: the parser and the assembly give a
    /// system or a typed error (a panic fails the test).
    #[test]
    fn any_field_any_value_parses_and_assembles_or_errs(
        pick in any::<prop::sample::Index>(),
        x in wild_json(),
    ) {
        let mut v = faulty();
        let paths = scalar_paths(&v);
        let (c, p) = &paths[pick.index(paths.len())];
        set_path(&mut v, *c, p, x);
        if let Ok(sys) = system(&v) {
            let _ = empt_core::integrate::initial_state(&sys);
            let _ = empt_core::settle::settle_time(&sys);
            let _ = empt_core::modal::modes(&sys);
        }
    }

    /// Any numeric field scaled by a wild factor: a short run ends (result or typed error)
    /// within its step budget.
    #[test]
    fn a_short_run_of_any_valid_model_ends(
        pick in any::<prop::sample::Index>(),
        scale in prop_oneof![Just(1e-12), Just(1e-6), Just(1e-3), Just(0.5), Just(2.0), Just(1e3), Just(1e6), Just(1e12)],
        method in prop_oneof![Just(Method::Dopri5), Just(Method::Tsit5), Just(Method::Exponential), Just(Method::GAlpha { rho_inf: 0.9 })],
    ) {
        let mut v = faulty();
        let paths: Vec<_> = scalar_paths(&v)
            .into_iter()
            .filter(|(c, p)| {
                let mut cur = &v["components"][*c];
                for k in p {
                    cur = match k.parse::<usize>() { Ok(i) if cur.is_array() => &cur[i], _ => &cur[k.as_str()] };
                }
                cur.is_f64()
            })
            .collect();
        let (c, p) = &paths[pick.index(paths.len())];
        let mut cur = v["components"][*c].clone();
        for k in p {
            cur = match k.parse::<usize>() { Ok(i) if cur.is_array() => cur[i].clone(), _ => cur[k.as_str()].clone() };
        }
        set_path(&mut v, *c, p, json!(cur.as_f64().unwrap() * scale));
        if let Ok(sys) = system(&v) {
            // a tight budget keeps each case short; it must end in a result or a typed error
            let o = SimOptions { method, max_steps: Some(20_000), ..short(0.004, 2000.0) };
            let _ = simulate(&sys, &o, &mut |_| true);
        }
    }

    /// The detection pipeline on random settings and records: a result or a typed error.
    #[test]
    fn the_pipeline_on_any_settings_ends(
        mesh in prop_oneof![(1e-12..1e6f64).prop_map(Line::Order), (1e-9..1e9f64).prop_map(Line::Hz)],
        fault in prop::option::of((1e-12..1e3f64).prop_map(Line::Order)),
        lo in -10.0..3000.0f64,
        width in -10.0..3000.0f64,
        harmonics in prop_oneof![Just(0usize), 1usize..8, Just(usize::MAX)],
        zero_width in prop_oneof![0usize..4, Just(usize::MAX)],
        spr in prop::option::of(prop_oneof![0usize..64, Just(1usize << 40), Just(usize::MAX)]),
        nominal in prop::option::of(prop_oneof![Just(1e-9), 1.0..100.0f64, Just(1e9)]),
        sidebands in prop_oneof![0usize..5, Just(usize::MAX)],
        fs in prop_oneof![Just(5000.0), Just(0.0), Just(-1.0), Just(1e12), Just(f64::NAN)],
        revs in 0.5..30.0f64,
        last in prop::option::of(prop_oneof![Just(f64::NAN), Just(1e300), Just(-1.0)]),
    ) {
        let (mut angle, d, q) = record(5000.0, revs);
        if let (Some(x), Some(a)) = (last, angle.last_mut()) {
            *a = x;
        }
        let mut cfg = ResidualConfig::new(fs, mesh);
        cfg.fault = fault;
        cfg.band = empt_core::signal::Band::Hz { lo, hi: lo + width };
        cfg.n_mesh_harmonics = harmonics;
        cfg.zero_width = zero_width;
        cfg.samples_per_rev = spr;
        cfg.nominal_speed_hz = nominal;
        cfg.n_sidebands = sidebands;
        let _ = residual(cfg, &angle, &d, &q);
        let _ = OrderResampler::new().plan_grid(&angle, fs, spr, None);
    }
}
