//! Core physics against independent values: closed forms, the steady-state algebra, a second
//! method, and convergence rates.
mod common;

use empt_core::error::{EmptError, ModelError};
use empt_core::integrate::{initial_state, simulate, Method, SimOptions};
use empt_core::modal;
use empt_core::model::System;
use empt_core::spec::ModelSpec;
use serde_json::{json, Value};
use std::f64::consts::PI;

fn opts(duration: f64, fs: f64, method: Method, channels: &[&str]) -> SimOptions {
    SimOptions {
        duration,
        fs,
        method,
        channels: Some(channels.iter().map(|s| s.to_string()).collect()),
        ..Default::default()
    }
}

fn ch<'a>(out: &'a empt_core::integrate::SimOutput, name: &str) -> &'a [f64] {
    &out.get(name).unwrap().data
}

/// Two inertias on a spring, reference port at rest: w^2 = k (1/J1 + 1/J2).
fn two_inertia(j1: f64, j2: f64, k: f64, c: f64) -> Value {
    json!({"components": [
        {"type": "inertia", "name": "a", "inertia": j1},
        {"type": "inertia", "name": "b", "inertia": j2},
        {"type": "coupling", "name": "shaft", "between": ["a", "b"], "stiffness": k, "damping": c}],
        "reference": {"port": "a", "speed": {"kind": "constant", "rpm": 0.0}}})
}

#[test]
fn planet_modes_closed_form_and_multiplicity() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, None));
    let m = modal::modes(&sys).unwrap();
    // planet mode: sun and carrier still, each planet on its two meshes:
    // w^2 = (kbar_sp + kbar_ap) r_bp^2 / J_p, kbar = k_min + (eps-1)(k_max-k_min)
    let kbar = 1.4e8 + 0.6 * (2e8 - 1.4e8);
    let f_planet = (2.0 * kbar * 25.87e-3f64.powi(2) / 2.25e-4).sqrt() / (2.0 * PI);
    let n_close = m.frequencies_hz.iter().filter(|f| ((*f - f_planet) / f_planet).abs() < 1e-9).count();
    assert_eq!(n_close, 2 * (4 - 1), "two stages x (P-1) planet modes at {f_planet} Hz: {:?}", m.frequencies_hz);
    let labelled = m.labels.iter().filter(|l| l.starts_with("planet mode")).count();
    assert_eq!(labelled, 6, "{:?}", m.labels);
}

#[test]
fn planet_mode_multiplicity_for_other_planet_counts() {
    for p in [3u32, 5] {
        let mut v = common::testbed_json(600.0, 12.1, None);
        for c in v["components"].as_array_mut().unwrap() {
            if c["type"] == "planetary" {
                c["planets"] = json!(p);
            }
        }
        let sys = common::build(&v);
        let m = modal::modes(&sys).unwrap();
        let kbar = 1.76e8;
        let f_planet = (2.0 * kbar * 25.87e-3f64.powi(2) / 2.25e-4).sqrt() / (2.0 * PI);
        let n_close = m.frequencies_hz.iter().filter(|f| ((*f - f_planet) / f_planet).abs() < 1e-9).count();
        assert_eq!(n_close, 2 * (p as usize - 1));
    }
}

#[test]
fn rigid_mode_at_zero_and_one_per_dof() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, None));
    let m = modal::modes(&sys).unwrap();
    // 13 DOFs: motor, 2 suns, 8 planets, merged carrier, generator
    assert_eq!(m.frequencies_hz.len(), 13);
    assert_eq!(m.frequencies_hz[0], 0.0);
    assert!(m.frequencies_hz[1] > 1.0);
    assert_eq!(m.labels[0], "rigid");
    // mass normalisation phi^T M phi = 1
    let mass = sys.mass();
    for c in 0..13 {
        let s: f64 = (0..13).map(|i| mass[i] * m.shapes[(i, c)].powi(2)).sum();
        assert!((s - 1.0).abs() < 1e-9);
    }
}

#[test]
fn stage_ratio_is_one_quarter() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, None));
    let s = sys.port("stage1.sun", "").unwrap();
    let c = sys.port("stage1.carrier", "").unwrap();
    // w_c / w_s = r_bs / (2 r_bc) = 25.87 / (2 x 51.74) = 1/4
    assert!((sys.kappa[c] / sys.kappa[s] - 0.25).abs() < 1e-12);
    // mesh frequency at 600 rpm: 84 teeth x 2.5 Hz carrier = 210 Hz (Table 5.4)
    let f = sys.mesh_frequencies_hz();
    assert!((f[0].1 - 210.0).abs() < 1e-9, "{f:?}");
}

#[test]
fn two_mass_reduction_matches_5_6_and_5_9() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, None));
    let tm = modal::two_mass(&sys, None).unwrap();
    assert_eq!(tm.coupling, "coupling2");
    // (5.6) by hand: J_s1 + J_s2 + 2 J_p P/4 + 2 (J_c + P M_p r_bc^2)/16
    let (js, jp, jc, mp, rbc) = (2.25e-4, 2.25e-4, 1.32e-2, 0.576, 51.74e-3);
    let j_eq =
        (js + 8.7e-4 / 2.0) + (js + 8.8e-3 / 2.0) + 2.0 * jp * 4.0 / 4.0 + 2.0 * (jc + 4.0 * mp * rbc * rbc) / 16.0;
    let j_l = 0.013 + 8.8e-3 / 2.0;
    assert!((tm.j_eq - j_eq).abs() < 1e-12, "{} vs {}", tm.j_eq, j_eq);
    assert!((tm.j_l - j_l).abs() < 1e-15);
    let f_n = (54000.0 * (1.0 / j_eq + 1.0 / j_l)).sqrt() / (2.0 * PI);
    assert!((tm.f_n_hz - f_n).abs() < 1e-9);
}

#[test]
fn two_inertia_frequency_and_free_response() {
    let (j1, j2, k) = (0.02, 0.005, 1.0e4);
    let sys = common::build(&two_inertia(j1, j2, k, 0.0));
    let w = (k * (1.0 / j1 + 1.0 / j2)).sqrt();
    let m = modal::modes(&sys).unwrap();
    assert!((m.frequencies_hz[1] - w / (2.0 * PI)).abs() < 1e-9 * w);
    // free response from a twist theta0 with zero momentum: twist(t) = theta0 cos(w t);
    // the implicit midpoint rule (galpha, rho_inf = 1) rotates by exactly 2 atan(w h / 2) a step
    let th0 = 1e-3;
    let h = 2e-6;
    for (method, wd, tol) in [
        (Method::Dopri5, w, 1e-5),
        (Method::Tsit5, w, 1e-5),
        (Method::GAlpha { rho_inf: 1.0 }, 2.0 / h * (w * h / 2.0).atan(), 1e-8),
    ] {
        let mut o = opts(0.05, 20000.0, method, &["shaft.twist"]);
        o.initial_deviation = vec![("a".into(), th0 * j2 / (j1 + j2), 0.0), ("b".into(), -th0 * j1 / (j1 + j2), 0.0)];
        o.rtol = 1e-9;
        o.dt = Some(h);
        let out = simulate(&sys, &o, &mut |_| true).unwrap();
        let tw = ch(&out, "shaft.twist");
        let err = out.t.iter().zip(tw).map(|(t, x)| (x - th0 * (wd * t).cos()).abs()).fold(0.0, f64::max);
        assert!(err < tol * th0, "{method:?}: {err}");
    }
}

/// Planetary stage + load inertia, constant mesh stiffness, no damping, at rest.
fn undamped_stage() -> Value {
    let mesh = json!({"stiffness": {"kind": "constant", "k": 1.8e8}, "damping": 0.0});
    json!({"components": [
        {"type": "inertia", "name": "drive", "inertia": 0.01},
        {"type": "coupling", "name": "c1", "between": ["drive", "st.sun"], "stiffness": 2000.0, "damping": 0.0},
        {"type": "planetary", "name": "st", "planets": 3, "teeth_sun": 28, "teeth_planet": 28, "teeth_ring": 84,
         "base_radius_sun": 25.87e-3, "base_radius_planet": 25.87e-3, "base_radius_carrier": 51.74e-3,
         "inertia_sun": 2.25e-4, "inertia_planet": 2.25e-4, "inertia_carrier": 1.32e-2, "planet_mass": 0.576,
         "sun_mesh": mesh, "ring_mesh": mesh},
        {"type": "inertia", "name": "load", "inertia": 0.02},
        {"type": "coupling", "name": "c2", "between": ["st.carrier", "load"], "stiffness": 5000.0, "damping": 0.0}],
        "reference": {"port": "drive", "speed": {"kind": "constant", "rpm": 0.0}}})
}

fn energy(sys: &System, out: &empt_core::integrate::SimOutput, k: usize) -> f64 {
    // kinetic + elastic, from recorded speeds and deflections
    let mut e = 0.0;
    for d in &sys.dofs {
        let w = out.get(&format!("{}.speed", d.name)).unwrap().data[k];
        e += 0.5 * d.inertia * w * w;
    }
    for el in &sys.elements {
        let d =
            out.get(&format!("{}.{}", el.name, if el.name.contains('.') { "dte" } else { "twist" })).unwrap().data[k];
        e += 0.5 * el.mean_k * d * d;
    }
    e
}

#[test]
fn energy_is_conserved_without_damping() {
    let sys = common::build(&undamped_stage());
    let mut names: Vec<String> = sys.dofs.iter().map(|d| format!("{}.speed", d.name)).collect();
    for el in &sys.elements {
        names.push(format!("{}.{}", el.name, if el.name.contains('.') { "dte" } else { "twist" }));
    }
    for (method, tol) in [(Method::GAlpha { rho_inf: 1.0 }, 1e-9), (Method::Dopri5, 1e-6), (Method::Tsit5, 1e-6)] {
        let o = SimOptions {
            duration: 0.05,
            fs: 10000.0,
            method,
            rtol: 1e-9,
            dt: Some(5e-6),
            channels: Some(names.clone()),
            initial_deviation: vec![("drive".into(), 1e-3, 0.0), ("st.planet1".into(), 2e-5, 0.0)],
            ..Default::default()
        };
        let out = simulate(&sys, &o, &mut |_| true).unwrap();
        let e0 = energy(&sys, &out, 0);
        let drift = (0..out.t.len()).map(|k| (energy(&sys, &out, k) - e0).abs()).fold(0.0, f64::max) / e0;
        assert!(drift < tol, "{method:?}: relative energy drift {drift}");
    }
}

/// Error of the faulty testbed's ring-mesh force at the end of a short run vs a fine reference.
fn testbed_error(method: Method, dt: f64, reference: &[f64]) -> f64 {
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let names = ["stage2.ring_planet1.force", "generator.speed"];
    let mut o = opts(0.03, 1000.0, method, &names);
    o.dt = Some(dt);
    o.rtol = 1.0e-1; // error control off: dt fixes the step
    let out = simulate(&sys, &o, &mut |_| true).unwrap();
    let f = ch(&out, names[0]);
    f.iter().zip(reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
}

#[test]
fn both_methods_converge_at_their_order_on_the_testbed() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let names = ["stage2.ring_planet1.force", "generator.speed"];
    let mut o = opts(0.03, 1000.0, Method::Dopri5, &names);
    o.rtol = 1e-12;
    o.dt = Some(2e-6);
    let reference = simulate(&sys, &o, &mut |_| true).unwrap();
    let r = ch(&reference, names[0]).to_vec();
    // generalized-alpha: second order
    let e1 = testbed_error(Method::GAlpha { rho_inf: 0.9 }, 8e-6, &r);
    let e2 = testbed_error(Method::GAlpha { rho_inf: 0.9 }, 4e-6, &r);
    let order = (e1 / e2).log2();
    assert!((order - 2.0).abs() < 0.3, "galpha order {order} ({e1} -> {e2})");
    // Dormand-Prince: fifth order (events located; dense output only between samples)
    let e1 = testbed_error(Method::Dopri5, 40e-6, &r);
    let e2 = testbed_error(Method::Dopri5, 20e-6, &r);
    let order = (e1 / e2).log2();
    assert!(order > 4.5, "dopri5 order {order} ({e1} -> {e2})");
    // Tsitouras: fifth order too
    let e1 = testbed_error(Method::Tsit5, 40e-6, &r);
    let e2 = testbed_error(Method::Tsit5, 20e-6, &r);
    let order = (e1 / e2).log2();
    assert!(order > 4.5, "tsit5 order {order} ({e1} -> {e2})");
}

#[test]
fn dense_output_between_steps_converges_on_the_free_response() {
    // fixed steps of 10 samples: nine of every ten samples come from the interpolant, whose
    // error (local O(h^5) for both 4th-order interpolants) must fall with h like the steps'
    let (j1, j2, k) = (0.02, 0.005, 1.0e4);
    let sys = common::build(&two_inertia(j1, j2, k, 0.0));
    let w = (k * (1.0 / j1 + 1.0 / j2)).sqrt();
    let th0 = 1e-3;
    for method in [Method::Dopri5, Method::Tsit5] {
        let err = |h: f64| {
            let mut o = opts(0.02, 10.0 / h, method, &["shaft.twist"]);
            o.initial_deviation =
                vec![("a".into(), th0 * j2 / (j1 + j2), 0.0), ("b".into(), -th0 * j1 / (j1 + j2), 0.0)];
            o.rtol = 1e-1; // error control off: dt fixes the step
            o.dt = Some(h);
            let out = simulate(&sys, &o, &mut |_| true).unwrap();
            let tw = ch(&out, "shaft.twist");
            // the samples strictly between steps
            let between = |i: &usize| i % 10 != 0;
            (0..tw.len()).filter(between).map(|i| (tw[i] - th0 * (w * out.t[i]).cos()).abs()).fold(0.0, f64::max)
        };
        let (e1, e2) = (err(2e-4), err(1e-4));
        let order = (e1 / e2).log2();
        assert!(order > 3.8 && e2 < 1e-3 * th0, "{method:?}: dense-output order {order} ({e1} -> {e2})");
    }
}

#[test]
fn condition_one_steady_state() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, None));
    // 16.69 ohm, i_q -3.534 A, i_d -3.964 A: an independent PMSM simulator (docs/model.md, operating point)
    let y = initial_state(&sys).unwrap();
    let g = sys.machines.iter().find(|m| m.name == "generator").unwrap();
    let (i_d, i_q) = g.params.currents(y[g.state], y[g.state + 1]);
    assert!((i_q + 3.534).abs() < 2e-3 && (i_d + 3.964).abs() < 2e-3, "{i_d} {i_q}");
    // the run stays there: mean torque and speed over 0.5 s
    let out = simulate(
        &sys,
        &opts(0.5, 5000.0, Method::Dopri5, &["generator.torque", "generator.speed", "motor.torque"]),
        &mut |_| true,
    )
    .unwrap();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!((mean(ch(&out, "generator.torque")) + 12.1).abs() < 1e-3 * 12.1);
    assert!((mean(ch(&out, "generator.speed")) - 20.0 * PI).abs() < 1e-4 * 20.0 * PI);
    assert!((mean(ch(&out, "motor.torque")) - 12.1).abs() < 1e-3 * 12.1);
}

#[test]
fn methods_agree_on_the_cracked_testbed() {
    // a second method as the independent value: galpha at a fine step vs dopri5 at tight tolerance
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let names = ["stage2.ring_planet1.force"];
    let mut a = opts(0.2, 5000.0, Method::Dopri5, &names);
    a.rtol = 1e-8;
    let mut b = opts(0.2, 5000.0, Method::GAlpha { rho_inf: 1.0 }, &names);
    b.dt = Some(2e-6);
    let (ra, rb) = (simulate(&sys, &a, &mut |_| true).unwrap(), simulate(&sys, &b, &mut |_| true).unwrap());
    let (fa, fb) = (ch(&ra, names[0]), ch(&rb, names[0]));
    let ripple = fa.iter().cloned().fold(f64::MIN, f64::max) - fa.iter().cloned().fold(f64::MAX, f64::min);
    let err = fa.iter().zip(fb).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(err < 2e-3 * ripple, "max difference {err} N vs ripple {ripple} N");
}

fn expect_invalid(v: Value, field_part: &str) {
    let res = ModelSpec::from_json(&v.to_string())
        .map_err(EmptError::from)
        .and_then(|s| System::build(&s).map_err(EmptError::from));
    let err = res.expect_err("must be rejected");
    let text = err.to_string();
    assert!(text.contains(field_part), "error `{text}` should name `{field_part}`");
}

#[test]
fn invalid_inputs_raise_typed_errors_naming_the_field() {
    let base = common::testbed_json(600.0, 12.1, None);
    let mut v = base.clone();
    v["components"][0]["inertia"] = json!(-0.013);
    expect_invalid(v, "components[0].inertia");
    let mut v = base.clone();
    v["components"][2]["teeth_sun"] = json!(0);
    expect_invalid(v, "components[2].teeth_sun");
    let mut v = base.clone();
    v["components"][2]["teeth_ring"] = json!(85);
    let s = ModelSpec::from_json(&v.to_string()).unwrap();
    assert!(matches!(System::build(&s), Err(ModelError::ToothCounts { .. })));
    let mut v = base.clone();
    v["components"][1]["between"] = json!(["motor", "stage9.sun"]);
    let s = ModelSpec::from_json(&v.to_string()).unwrap();
    match System::build(&s) {
        Err(ModelError::UnknownComponent { name, field, .. }) => {
            assert_eq!(name, "stage9.sun");
            assert_eq!(field, "components[1].between[1]");
        }
        other => panic!("{other:?}"),
    }
    let mut v = base.clone();
    v["components"][2]["sun_mesh"]["stiffness"]["k_min"] = json!(-1.0);
    expect_invalid(v, "components[2].sun_mesh.stiffness.k_min");
    let mut v = base.clone();
    v["components"][2]["color"] = json!("red");
    expect_invalid(v, "color");
    // NaN is not JSON: Python sends it as a token the parser rejects with its position
    let text = base.to_string().replacen("0.013", "NaN", 1);
    assert!(ModelSpec::from_json(&text).is_err());
    let mut v = base;
    v["components"][4]["faults"] = json!([{"gear": "annulus", "tooth": 90, "stiffness_drop": 2e7}]);
    expect_invalid(v, "components[4].faults[0].tooth");
}

#[test]
fn divergence_names_time_and_dof() {
    // negative damping makes the free two-inertia rig grow without bound
    let sys = common::build(&two_inertia(0.02, 0.005, 1e4, 0.0));
    let mut sys = sys;
    sys.elements[0].damping = -50.0;
    let mut o = opts(5.0, 1000.0, Method::Dopri5, &["shaft.twist"]);
    o.initial_deviation = vec![("a".into(), 1e-3, 0.0)];
    match simulate(&sys, &o, &mut |_| true) {
        Err(EmptError::Integration(empt_core::error::IntegrationError::Diverged { t, dof, .. })) => {
            assert!(t > 0.0 && t < 5.0);
            assert!(dof == "a" || dof == "b" || dof.contains("a (") || dof.contains("b ("), "{dof}");
        }
        other => panic!("{:?}", other.map(|o| o.stats)),
    }
}

/// Diesel engine (2.1-2.2) on a stiff shaft to a load inertia with viscous drag.
fn engine_rig(pulsation: f64) -> Value {
    json!({"components": [
        {"type": "engine", "name": "engine", "inertia": 0.03, "speed": {"kind": "constant", "rpm": 800.0},
         "gain": 200.0, "delay": 0.01, "time_constant": 0.02, "governor_kp": 0.0, "governor_ki": 1e-3,
         "pulsation": [[3.0, pulsation, 0.0]]},
        {"type": "coupling", "name": "shaft", "between": ["engine", "load"], "stiffness": 1e6, "damping_ratio": 0.05},
        {"type": "inertia", "name": "load", "inertia": 0.01},
        {"type": "drag", "name": "loss", "port": "load", "model": {"kind": "viscous", "coefficient": 0.05}}]})
}

#[test]
fn engine_holds_speed_and_pulsation_gives_the_rigid_speed_ripple() {
    let w = 800.0 * PI / 30.0;
    // steady state: the engine produces the drag c w, speed at the command
    let sys = common::build(&engine_rig(0.0));
    let out =
        simulate(&sys, &opts(0.5, 2000.0, Method::Dopri5, &["engine.torque", "load.speed"]), &mut |_| true).unwrap();
    let last = out.t.len() - 1;
    assert!((ch(&out, "engine.torque")[last] - 0.05 * w).abs() < 1e-6 * 0.05 * w);
    assert!((ch(&out, "load.speed")[last] - w).abs() < 1e-6 * w, "{}", ch(&out, "load.speed")[last] - w);
    // firing pulsation A cos(3 theta) on a (nearly) rigid train (shaft mode 1.8 kHz vs 40 Hz):
    // speed ripple A / (J_total 3 w)
    let a = 50.0;
    let sys = common::build(&engine_rig(a));
    let mut o = opts(1.0, 20000.0, Method::Dopri5, &["load.speed"]);
    o.rtol = 1e-7;
    let out = simulate(&sys, &o, &mut |_| true).unwrap();
    let v = &ch(&out, "load.speed")[10000..];
    let ripple = 0.5 * (v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min));
    let expect = a / (0.04 * 3.0 * w);
    assert!((ripple / expect - 1.0).abs() < 0.01, "ripple {ripple} vs {expect}");
}

#[test]
fn dense_force_product_matches_csr_pass() {
    // the testbed (13 free DOFs, every element plain) takes the dense AVX2/FMA product where the
    // CPU has it; the CSR pass must give the same right-hand side to rounding
    use empt_core::dynamics::Dynamics;
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let mut y = initial_state(&sys).unwrap();
    for (i, v) in y.iter_mut().enumerate().take(2 * sys.n_free) {
        *v += 1e-6 * ((i as f64) * 0.7).sin(); // off the static equilibrium, so every term counts
    }
    let (mut dense, mut csr) = (Dynamics::new(&sys), Dynamics::new(&sys));
    csr.disable_dense_force();
    if !dense.dense_force() {
        eprintln!("no AVX2/FMA on this CPU: both runs take the CSR pass");
    }
    let n = y.len();
    for &t in &[0.0, 1.1e-3, 2.3e-3] {
        dense.set_modes(t, &y);
        csr.set_modes(t, &y);
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        dense.rhs(t, &y, &mut a);
        csr.rhs(t, &y, &mut b);
        // the sums cancel (stiff elements near static equilibrium), so rounding is relative
        // to the terms, ~1e3 times the result: 1e-9 of the largest entry still catches any
        // wrong or missing matrix entry, which would be O(1)
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            assert!((a[i] - b[i]).abs() <= 1e-9 * scale, "t {t}: ydot[{i}] dense {} csr {}", a[i], b[i]);
        }
    }
}

/// The RHS's assembled (CSR) mesh and coupling forces against the element-by-element stiffness
/// matrix of `System::stiffness_with`: d(acceleration)/dq = -M^-1 K(k_el), in every mesh
/// state the run passes through (the forces are linear in q, so the difference quotient is exact
/// to rounding).
#[test]
fn assembled_forces_match_element_stiffness_matrix() {
    use empt_core::dynamics::Dynamics;
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let y0 = initial_state(&sys).unwrap();
    let (n, nf) = (y0.len(), sys.n_free);
    let mut dy = Dynamics::new(&sys);
    for &t in &[0.0, 1.1e-3, 2.3e-3, 3.7e-3] {
        dy.set_modes(t, &y0);
        let k = sys.stiffness_with(dy.stiffness());
        let (mut f0, mut f1) = (vec![0.0; n], vec![0.0; n]);
        dy.rhs(t, &y0, &mut f0);
        for j in 0..nf {
            let mut y = y0.clone();
            let d = 1e-7;
            y[j] += d;
            dy.rhs(t, &y, &mut f1);
            for i in 0..nf {
                let got = (f1[nf + i] - f0[nf + i]) / d;
                let want = -k[(i, j)] / sys.dofs[i].inertia;
                let scale = k[(i, i)].abs().max(k[(j, j)].abs()) / sys.dofs[i].inertia;
                assert!((got - want).abs() <= 1e-6 * scale, "t {t}: d a_{i} / d q_{j} = {got}, K gives {want}");
            }
        }
    }
}

/// The next switch time is searched earliest first: a switch whose earliest time (the scan's
/// lower bound on its crossing) is past the least prediction found is not evaluated. Along a
/// run of the cracked testbed, at states the mode setting saw and at states it did not, the
/// search gives the least prediction over every active switch (each switch's angle and rate,
/// its distance to the next breakpoint along the rate, computed here from the breakpoints).
#[test]
fn the_pruned_next_switch_search_gives_the_least_prediction_over_every_switch() {
    use empt_core::dynamics::Dynamics;
    use empt_core::integrate::Session;
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let opts = SimOptions { duration: 0.05, fs: 1000.0, settle: 0.0, ..Default::default() };
    let mut session = Session::new(sys.clone(), &opts).unwrap();
    let mut dy = Dynamics::new(&sys);
    let least = |dy: &Dynamics, t: f64, y: &[f64]| -> f64 {
        let mut best = f64::INFINITY;
        for (s, sw) in sys.switches.iter().enumerate().filter(|(_, sw)| sw.active) {
            let (a, r) = dy.switch_angle(s, t, y);
            if r == 0.0 {
                continue;
            }
            let x = a.rem_euclid(2.0 * PI);
            let d = sw
                .breakpoints
                .iter()
                .map(|&b| (if r > 0.0 { b - x } else { x - b }).rem_euclid(2.0 * PI))
                .filter(|&d| d > 1e-6)
                .fold(f64::INFINITY, f64::min);
            best = best.min(t + d / r.abs());
        }
        best
    };
    let (mut t0, mut y0) = (session.time(), session.state().to_vec());
    dy.set_modes(t0, &y0);
    let mut pruned = 0;
    for k in 1..=400 {
        let t1 = k as f64 * 1e-4;
        session.advance_to(t1).unwrap();
        let y1 = session.state().to_vec();
        dy.check_step(t0, &y0, t1, &y1);
        dy.set_modes(t1, &y1);
        // (a state the mode setting did not see: the search itself)
        let mut y2 = y1.clone();
        y2[0] *= 1.0 + 1e-15;
        for y in [&y1, &y2] {
            let (got, want) = (dy.next_switch_time(t1, y), least(&dy, t1, y));
            assert!((got - want).abs() <= 1e-9 * (want - t1), "t = {t1}: {got} against {want}");
        }
        pruned += sys.switches.iter().enumerate().filter(|(s, sw)| sw.active && dy.earliest(*s) > t1).count();
        (t0, y0) = (t1, y1);
    }
    assert!(pruned > 400, "the scan left earliest times ahead of the states: {pruned}");
}
