//! Criterion benches of the faulty testbed (condition I, annulus crack 2e7 N/m on stage 2):
//! whole runs of 1 s at 50 kHz output with both integrators (throughput in steps per second;
//! real-time factor = 1 s / time), and the kernels a step is made of: one right-hand side, one
//! Dormand-Prince trial step's worth of RHS work, a mesh-switch event (check, locate,
//! switch), and assembly.
//!
//! The model is built from the same JSON description as the tests (copied here, so the bench
//! does not depend on test code). Setup (JSON parse, assembly, steady state) is outside every
//! timed closure except the `assembly` and `initial_state` benches, which time exactly that.
//!
//!     cargo bench -p empt_core --bench testbed
//!     cargo bench -p empt_core --bench testbed -- kernels      # only the kernels
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use empt_core::dynamics::{Crossing, Dynamics};
use empt_core::integrate::{initial_state, simulate, Method, SimOptions};
use empt_core::model::System;
use empt_core::spec::ModelSpec;
use serde_json::json;
use std::hint::black_box;
use std::time::Duration;

#[allow(dead_code)]
#[path = "../tests/common/mod.rs"]
mod common;
use common::testbed_json;

fn faulty_spec() -> ModelSpec {
    let fault = json!({"gear": "annulus", "tooth": 0, "stiffness_drop": 2e7});
    ModelSpec::from_json(&testbed_json(600.0, 12.1, Some(fault)).to_string()).expect("spec parses")
}

/// The channels a fault-detection run records: generator currents and angle, one ring mesh.
fn detection_channels() -> Vec<String> {
    ["generator.i_abc", "generator.encoder", "stage2.ring_planet1.force"].iter().map(|s| s.to_string()).collect()
}

fn options(method: Method, duration: f64, dt: Option<f64>, rtol: f64, channels: Option<Vec<String>>) -> SimOptions {
    SimOptions { duration, fs: 50_000.0, dt, method, rtol, channels, ..Default::default() }
}

fn whole_runs(cr: &mut Criterion) {
    let sys = System::build(&faulty_spec()).expect("model builds");
    let runs: Vec<(&str, SimOptions)> = vec![
        ("dopri5_rtol1e-6_default_channels", options(Method::Dopri5, 1.0, None, 1e-6, None)),
        ("dopri5_rtol1e-6", options(Method::Dopri5, 1.0, None, 1e-6, Some(detection_channels()))),
        ("dopri5_rtol1e-4", options(Method::Dopri5, 1.0, None, 1e-4, Some(detection_channels()))),
        ("galpha_dt20us", options(Method::GAlpha { rho_inf: 0.9 }, 1.0, Some(2e-5), 1e-6, Some(detection_channels()))),
        ("galpha_dt5us", options(Method::GAlpha { rho_inf: 0.9 }, 1.0, Some(5e-6), 1e-6, Some(detection_channels()))),
    ];
    let mut g = cr.benchmark_group("testbed_1s_50kHz");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(20));
    g.warm_up_time(Duration::from_secs(1));
    for (name, opts) in &runs {
        // one untimed run for the step count: throughput is then steps per second
        let out = simulate(&sys, opts, &mut |_| true).expect("run succeeds");
        let st = &out.stats;
        eprintln!(
            "{name}: steps {} rejected {} events {} located {} rhs {} factorizations {} jacobians {}",
            st.steps, st.rejected, st.events, st.located, st.rhs, st.factorizations, st.jacobians
        );
        g.throughput(Throughput::Elements(st.steps));
        g.bench_function(*name, |b| {
            b.iter(|| black_box(simulate(&sys, opts, &mut |_| true).expect("run succeeds").stats.steps))
        });
    }
    g.finish();
}

/// A state of the testbed just before a mesh switch: the steady state moved rigidly (the
/// deviations barely move in 1 ms) to the first time whose 1 us trial step passes a switch;
/// returns that time, the time 1 us on (past the switch) and the state.
fn state_near_switch(sys: &System) -> (f64, f64, Vec<f64>) {
    let y0 = initial_state(sys).expect("steady state");
    let mut dy = Dynamics::new(sys);
    dy.set_modes(0.0, &y0);
    let h = 1e-6;
    let k = (0..100_000)
        .find(|&k| dy.check_step(k as f64 * h, &y0, (k + 1) as f64 * h, &y0) == Crossing::Passed)
        .expect("a switch within 0.1 s");
    (k as f64 * h, (k + 1) as f64 * h, y0)
}

fn kernels(cr: &mut Criterion) {
    let spec = faulty_spec();
    let sys = System::build(&spec).expect("model builds");
    let y = initial_state(&sys).expect("steady state");
    let n = y.len();
    let mut g = cr.benchmark_group("kernels");
    g.sample_size(50);
    g.measurement_time(Duration::from_secs(3));

    // one right-hand side evaluation (33 states, 18 elements, 2 machines)
    {
        let mut dy = Dynamics::new(&sys);
        dy.set_modes(0.0, &y);
        let mut yd = vec![0.0; n];
        let mut t = 0.0;
        g.bench_function("rhs", |b| {
            b.iter(|| {
                t += 1e-9;
                dy.rhs(black_box(t), black_box(&y), &mut yd);
                black_box(yd[0])
            })
        });
    }
    // the RHS work of one Dormand-Prince step: 6 stages (FSAL) with the stage combinations,
    // built from the public RHS so it shows what a step costs without the driver around it
    {
        let mut dy = Dynamics::new(&sys);
        dy.set_modes(0.0, &y);
        let mut k: Vec<Vec<f64>> = (0..7).map(|_| vec![0.0; n]).collect();
        dy.rhs(0.0, &y, &mut k[0]);
        let mut tmp = vec![0.0; n];
        let h = 2e-5;
        let c = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
        let a: [&[f64]; 6] = [
            &[0.2],
            &[3.0 / 40.0, 9.0 / 40.0],
            &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
            &[19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0],
            &[9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0],
            &[35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
        ];
        g.bench_function("dopri5_step_rhs_work", |b| {
            b.iter(|| {
                for s in 0..6 {
                    for i in 0..n {
                        let mut acc = 0.0;
                        for (j, aij) in a[s].iter().enumerate() {
                            acc += aij * k[j][i];
                        }
                        tmp[i] = y[i] + h * acc;
                    }
                    let (head, tail) = k.split_at_mut(s + 1);
                    let _ = head;
                    dy.rhs(c[s + 1] * h, &tmp, &mut tail[0]);
                }
                black_box(k[6][0])
            })
        });
    }
    // one step of the real driver: a 1 ms run (about 50 steps and a few events) per iteration;
    // divide by the printed step count. Includes initial_state (benched below) and recording.
    {
        for (name, method, dt) in
            [("dopri5", Method::Dopri5, None), ("galpha", Method::GAlpha { rho_inf: 0.9 }, Some(2e-5))]
        {
            let opts = options(method, 1e-3, dt, 1e-6, Some(vec!["stage2.ring_planet1.force".into()]));
            let out = simulate(&sys, &opts, &mut |_| true).expect("run succeeds");
            eprintln!(
                "{name}_1ms: steps {} events {} located {} rhs {}",
                out.stats.steps, out.stats.events, out.stats.located, out.stats.rhs
            );
            g.throughput(Throughput::Elements(out.stats.steps));
            g.bench_function(format!("{name}_run_1ms"), |b| {
                b.iter(|| black_box(simulate(&sys, &opts, &mut |_| true).expect("run").stats.steps))
            });
        }
        g.throughput(Throughput::Elements(1));
    }
    // event kernels near a mesh switch: check a trial step (every step), and the work of an
    // event (the passed-event list, the event function, the mode switch)
    {
        let (t, te, ys) = state_near_switch(&sys);
        let mut dy = Dynamics::new(&sys);
        dy.set_modes(t, &ys);
        // a trial step 2 us long passes the switch less than 1 us ahead
        let h = 2e-6;
        let t1 = t + h;
        let crossing = dy.check_step(t, &ys, t1, &ys);
        eprintln!("event kernels: t = {t:.3e}, switch before {te:.3e}, check_step over 2 us = {crossing:?}");
        g.bench_function("check_step_near_switch", |b| {
            b.iter(|| black_box(dy.check_step(black_box(t), &ys, t1, &ys) == Crossing::Passed))
        });
        g.bench_function("passed_events_and_value", |b| {
            b.iter(|| {
                let evs = dy.passed_events(t, &ys, t1, &ys);
                let mut s = 0.0;
                for ev in &evs {
                    s += dy.event_value(ev, t + 0.5 * h, &ys);
                }
                black_box(s)
            })
        });
        g.bench_function("set_modes_at_switch", |b| {
            b.iter_batched(
                || {
                    let mut d = Dynamics::new(&sys);
                    d.set_modes(t, &ys);
                    d
                },
                |mut d| black_box(d.set_modes(te, &ys)),
                BatchSize::SmallInput,
            )
        });
    }
    // assembly and steady state
    g.bench_function("assembly_System_build", |b| {
        b.iter(|| black_box(System::build(black_box(&spec)).expect("builds").n_states))
    });
    g.bench_function("initial_state", |b| b.iter(|| black_box(initial_state(black_box(&sys)).expect("steady")[0])));
    g.finish();
}

criterion_group!(kernel_benches, kernels);
criterion_group!(run_benches, whole_runs);
criterion_main!(kernel_benches, run_benches);
