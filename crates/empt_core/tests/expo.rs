//! The exponential method (`Method::Exponential`, ETD2RK on each element-state combination's
//! linearisation) against independent values: the closed-form response of a linear
//! constant-coefficient model, DOPRI5 at rtol 1e-10 on the testbed, a run-up and the rattle rig
//! (backlash), its order on a model with explicit time dependence, and the DOPRI5 fallback where
//! the modal basis is defective.
mod common;

use empt_core::integrate::{simulate, Method, SimOptions, SimOutput};
use empt_core::model::System;
use serde_json::{json, Value};

fn run(sys: &System, method: Method, duration: f64, fs: f64, rtol: f64, channels: &[&str]) -> SimOutput {
    let o = SimOptions {
        duration,
        fs,
        method,
        rtol,
        channels: Some(channels.iter().map(|s| s.to_string()).collect()),
        ..Default::default()
    };
    simulate(sys, &o, &mut |_| true).unwrap()
}

fn ch<'a>(out: &'a SimOutput, name: &str) -> &'a [f64] {
    &out.get(name).unwrap().data
}

/// max |a - b| over the peak-to-peak of b
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let ptp = b.iter().cloned().fold(f64::MIN, f64::max) - b.iter().cloned().fold(f64::MAX, f64::min);
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / ptp
}

/// An inertia on a damped shaft from a speed source at rest: one damped oscillator.
fn oscillator(j: f64, k: f64, c: f64, forcing: Option<[f64; 3]>, rpm: f64) -> Value {
    let mut comps = vec![
        json!({"type": "speed_source", "name": "drive", "speed": {"kind": "constant", "rpm": rpm}}),
        json!({"type": "inertia", "name": "b", "inertia": j}),
        json!({"type": "coupling", "name": "shaft", "between": ["drive", "b"], "stiffness": k, "damping": c}),
    ];
    if let Some(h) = forcing {
        comps.push(json!({"type": "torque_source", "name": "pulse", "port": "b", "harmonics": [h]}));
    }
    json!({"components": comps})
}

#[test]
fn exact_on_a_linear_constant_coefficient_model_in_a_few_steps() {
    let (j, k, c): (f64, f64, f64) = (0.005, 1.0e4, 0.5);
    let sys = common::build(&oscillator(j, k, c, None, 0.0));
    let w = (k / j).sqrt();
    let zeta = c / (2.0 * (k * j).sqrt());
    let wd = w * (1.0 - zeta * zeta).sqrt();
    let q0 = 1e-3;
    let mut o = SimOptions {
        duration: 0.05,
        fs: 20000.0,
        method: Method::Exponential,
        rtol: 1e-3,
        channels: Some(vec!["b.theta".into()]),
        initial_deviation: vec![("b".into(), q0, 0.0)],
        ..Default::default()
    };
    let out = simulate(&sys, &o, &mut |_| true).unwrap();
    // the matrix exponential of [[0, 1], [-k/J, -c/J]] applied to (q0, 0), in closed form
    let exact = |t: f64| q0 * (-zeta * w * t).exp() * ((wd * t).cos() + zeta * w / wd * (wd * t).sin());
    let err = out.t.iter().zip(ch(&out, "b.theta")).map(|(t, x)| (x - exact(*t)).abs()).fold(0.0, f64::max);
    assert!(err < 1e-10 * q0, "error {err} of {q0}");
    // 11 periods of the 225 Hz mode in 0.05 s: the steps are bounded by the step cap (10 ms),
    // not by the mode (DOPRI5 takes hundreds)
    assert!(out.stats.steps <= 10, "{} steps", out.stats.steps);
    o.method = Method::Dopri5;
    let rk = simulate(&sys, &o, &mut |_| true).unwrap();
    assert!(rk.stats.steps > 4 * out.stats.steps, "dopri5 {} steps, exponential {}", rk.stats.steps, out.stats.steps);
}

#[test]
fn agrees_with_dopri5_at_1e_10_on_the_cracked_testbed() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let names = ["stage2.ring_planet1.force", "generator.i_abc", "generator.speed"];
    let reference = run(&sys, Method::Dopri5, 0.1, 50000.0, 1e-10, &names);
    let expo = run(&sys, Method::Exponential, 0.1, 50000.0, 1e-6, &names);
    for name in names {
        let e = rel_err(ch(&expo, name), ch(&reference, name));
        assert!(e < 1e-6, "{name}: {e:.2e} of its peak-to-peak");
    }
    // one step per mesh switch: the kHz modes do not bound the step
    assert!(expo.stats.steps < reference.stats.steps / 20, "{} vs {}", expo.stats.steps, reference.stats.steps);
    // the microsecond steps between two meshes' switches were DOPRI5's (the agreement above
    // covers them)
    assert!(expo.stats.short_steps > 0 && expo.stats.short_steps < expo.stats.steps);
}

#[test]
fn agrees_with_dopri5_on_a_run_up() {
    let mut v = common::testbed_json(600.0, 12.1, Some(common::annulus_crack()));
    for c in v["components"].as_array_mut().unwrap() {
        if c["name"] == "motor" {
            c["drive"]["speed"] =
                json!({"kind": "ramp", "from_rpm": 300.0, "to_rpm": 600.0, "start": 0.02, "duration": 0.2});
        }
    }
    let sys = common::build(&v);
    let names = ["stage2.ring_planet1.force", "generator.i_abc"];
    let reference = run(&sys, Method::Dopri5, 0.25, 20000.0, 1e-10, &names);
    let expo = run(&sys, Method::Exponential, 0.25, 20000.0, 1e-6, &names);
    // and converging to it: rtol 1e-8 is 5x closer at least
    let expo8 = run(&sys, Method::Exponential, 0.25, 20000.0, 1e-8, &names);
    for name in names {
        let e = rel_err(ch(&expo, name), ch(&reference, name));
        let e8 = rel_err(ch(&expo8, name), ch(&reference, name));
        // (printed with --nocapture: the numbers docs/benchmarks.md gives)
        eprintln!("run-up, {name}: {e:.2e} of its peak-to-peak at rtol 1e-6, {e8:.2e} at 1e-8");
        assert!(e < 1e-5, "{name}: {e:.2e} of its peak-to-peak");
        assert!(e8 < e / 5.0, "{name}: {e:.2e} at rtol 1e-6, {e8:.2e} at 1e-8");
    }
}

#[test]
fn agrees_with_dopri5_on_the_rattle_rig_with_backlash() {
    let rig = json!({"components": [
        {"type": "speed_source", "name": "flywheel", "speed": {"kind": "constant", "rpm": 800}, "fluctuation": 12.57, "fluctuation_order": 3.0},
        {"type": "coupling", "name": "clutch", "between": ["flywheel", "gears.pinion"], "stiffness": 1000.0, "damping": 0.0},
        {"type": "spur", "name": "gears", "teeth_pinion": 25, "teeth_wheel": 25, "base_radius_pinion": 0.0469846,
         "base_radius_wheel": 0.0469846, "inertia_pinion": 7.0e-3, "inertia_wheel": 1.16e-3,
         "mesh": {"stiffness": {"kind": "constant", "k": 2.4e8}, "damping": 1347.597, "half_backlash": 50e-6}},
        {"type": "drag", "name": "wheel_bearings", "port": "gears.wheel", "model": {"kind": "coulomb", "torque": 0.02}},
        {"type": "drag", "name": "wheel_churning", "port": "gears.wheel", "model": {"kind": "viscous", "coefficient": 3.0e-4}}]});
    let sys = common::build(&rig);
    let names = ["gears.mesh.force", "gears.wheel.speed"];
    let reference = run(&sys, Method::Dopri5, 0.2, 20000.0, 1e-10, &names);
    let expo = run(&sys, Method::Exponential, 0.2, 20000.0, 1e-6, &names);
    for name in names {
        let e = rel_err(ch(&expo, name), ch(&reference, name));
        assert!(e < 1e-4, "{name}: {e:.2e} of its peak-to-peak");
    }
    assert!(expo.stats.events > 10, "the rig rattles: {} contact changes", expo.stats.events);
}

#[test]
fn second_order_under_explicit_time_dependence() {
    // a 30 Hz pulsating torque (order 3 at 600 rpm) on the 225 Hz oscillator: the remainder
    // F(t) is the forcing, which the method takes as linear over a step. The forcing is small
    // (1e-3 N.m: twists of 3e-7 rad, below the error scales), so the error test never binds
    // and `dt` fixes the step; the model is linear, so the relative error does not depend on
    // the amplitude.
    let sys = common::build(&oscillator(0.005, 1.0e4, 0.5, Some([3.0, 1e-3, 0.3]), 600.0));
    let names = ["shaft.twist"];
    let reference = run(&sys, Method::Dopri5, 0.2, 500.0, 1e-12, &names);
    let err = |dt: f64| {
        let o = SimOptions {
            duration: 0.2,
            fs: 500.0,
            method: Method::Exponential,
            dt: Some(dt),
            rtol: 1e-1,
            channels: Some(vec![names[0].into()]),
            ..Default::default()
        };
        let out = simulate(&sys, &o, &mut |_| true).unwrap();
        let n = (0.2 / dt).round() as u64;
        assert!((n..n + 5).contains(&out.stats.steps), "dt fixes the step: {} steps", out.stats.steps);
        rel_err(ch(&out, names[0]), ch(&reference, names[0]))
    };
    let (e1, e2) = (err(1e-3), err(5e-4));
    let order = (e1 / e2).log2();
    assert!((order - 2.0).abs() < 0.2, "order {order} ({e1:.2e} -> {e2:.2e})");
    // 66 steps per forcing period: 4e-4 of the twist's peak-to-peak
    assert!(e2 < 1e-3, "{e2}");
}

#[test]
fn a_defective_basis_falls_back_to_dopri5() {
    // two free inertias on a spring: the rigid-body mode is a Jordan block (q' = u, u' = 0),
    // which has no eigenbasis; the run goes on with DOPRI5 and keeps its accuracy
    let (j1, j2, k): (f64, f64, f64) = (0.02, 0.005, 1.0e4);
    let v = json!({"components": [
        {"type": "inertia", "name": "a", "inertia": j1},
        {"type": "inertia", "name": "b", "inertia": j2},
        {"type": "coupling", "name": "shaft", "between": ["a", "b"], "stiffness": k, "damping": 0.0}],
        "reference": {"port": "a", "speed": {"kind": "constant", "rpm": 0.0}}});
    let sys = common::build(&v);
    let w = (k * (1.0 / j1 + 1.0 / j2)).sqrt();
    let th0 = 1e-3;
    let o = SimOptions {
        duration: 0.05,
        fs: 20000.0,
        method: Method::Exponential,
        rtol: 1e-9,
        channels: Some(vec!["shaft.twist".into()]),
        initial_deviation: vec![("a".into(), th0 * j2 / (j1 + j2), 0.0), ("b".into(), -th0 * j1 / (j1 + j2), 0.0)],
        ..Default::default()
    };
    let out = simulate(&sys, &o, &mut |_| true).unwrap();
    let err =
        out.t.iter().zip(ch(&out, "shaft.twist")).map(|(t, x)| (x - th0 * (w * t).cos()).abs()).fold(0.0, f64::max);
    assert!(err < 1e-5 * th0, "{err}");
    assert_eq!(out.method, "exponential");
}

/// The recorder follows the electrical angle's sine and cosine from sample to sample: its phase
/// currents equal the inverse Park transform, with libm's `sin_cos`, of the recorded d/q
/// currents at the recorded angle, for both methods.
#[test]
fn recorded_phase_currents_are_the_inverse_park_transform_of_the_recorded_dq_currents() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let pp = sys.machines.iter().find(|m| m.name == "generator").expect("a generator").params.pole_pairs;
    let chans = ["generator.i_abc", "generator.i_d", "generator.i_q", "generator.theta"];
    for method in [Method::Dopri5, Method::Exponential] {
        let out = run(&sys, method, 0.2, 50_000.0, 1e-6, &chans);
        let (abc, id, iq, th) = (ch(&out, chans[0]), ch(&out, chans[1]), ch(&out, chans[2]), ch(&out, chans[3]));
        assert_eq!(abc.len(), 3 * th.len());
        let scale = iq.iter().chain(id).fold(0.0f64, |m, v| m.max(v.abs()));
        let mut worst = 0.0f64;
        for k in 0..th.len() {
            let want = empt_core::signal::dq_to_abc_sample(id[k], iq[k], pp * th[k]);
            for p in 0..3 {
                worst = worst.max((abc[3 * k + p] - want[p]).abs());
            }
        }
        assert!(worst <= 1e-13 * scale, "{method:?}: {worst:e} A of {scale:e} A");
    }
}

/// A plain element's force and deflection are recorded as one combination of the state over a
/// step (one dot product over the modes): they equal the general recorder's `k d + c v` from
/// the interpolated states (an acceleration channel beside them takes the general path), for
/// both methods. So do the other direct reads (currents, speed, angle, stiffness, encoder),
/// which are recorded a batch of samples at a time.
#[test]
fn a_force_recorded_as_one_combination_equals_the_force_from_the_states() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    // (the direct reads of every kind, recorded a batch of samples at a time, channel by
    // channel: Recorder::record_rows)
    let names = [
        "stage2.ring_planet1.force",
        "stage1.sun_planet2.force",
        "stage2.ring_planet1.dte",
        "generator.i_abc",
        "generator.i_d",
        "generator.speed",
        "generator.theta",
        "stage1.sun_planet1.stiffness",
        "generator.encoder",
    ];
    for method in [Method::Dopri5, Method::Exponential] {
        let fast = run(&sys, method, 0.2, 50_000.0, 1e-6, &names);
        let mut with_accel = names.to_vec();
        with_accel.push("generator.accel");
        let general = run(&sys, method, 0.2, 50_000.0, 1e-6, &with_accel);
        for name in names {
            let (a, b) = (ch(&fast, name), ch(&general, name));
            assert_eq!(a.len(), b.len());
            if name.ends_with("encoder") {
                // a count: the same, or one count apart where the angle sits on a boundary
                let count = std::f64::consts::TAU / 5000.0;
                let off = a.iter().zip(b).filter(|(x, y)| x != y).count();
                assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1.000_001 * count), "{method:?} {name}");
                assert!(off * 1000 <= a.len(), "{method:?} {name}: {off} samples differ");
                continue;
            }
            let mean = b.iter().sum::<f64>() / b.len() as f64;
            let ripple = b.iter().fold(0.0f64, |m, v| m.max((v - mean).abs()));
            let worst = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            // rounding of a sum of six products against the same sum in another order (found:
            // 2e-11 N of forces of 120 +- 80 N)
            assert!(worst <= 1e-12 * (ripple + mean.abs()), "{method:?} {name}: {worst:e} of ripple {ripple:e}");
        }
    }
}
