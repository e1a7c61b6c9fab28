//! integrate::Session against one simulate of the same run: advanced in pieces of any size,
//! it is the same solution to the integrator's tolerance; an input held at its model value
//! changes nothing; bad inputs are typed errors naming the field.
mod common;

use empt_core::error::{EmptError, IntegrationError};
use empt_core::integrate::{simulate, Input, Session, SimOptions};

const CH: [&str; 3] = ["generator.speed", "generator.i_q", "stage2.ring_planet1.force"];

fn opts(rtol: f64, duration: f64, fs: f64) -> SimOptions {
    SimOptions { duration, fs, rtol, channels: Some(CH.iter().map(|s| s.to_string()).collect()), ..Default::default() }
}

/// Largest |a - b| per channel over the samples `k = 1..`.
fn err(a: &[Vec<f64>], b: &empt_core::integrate::SimOutput) -> Vec<f64> {
    (0..CH.len())
        .map(|c| {
            let d = &b.get(CH[c]).unwrap().data;
            a.iter().enumerate().map(|(k, row)| (row[c] - d[k + 1]).abs()).fold(0.0, f64::max)
        })
        .collect()
}

#[test]
fn a_session_advanced_in_pieces_is_simulate_to_its_tolerance() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let (duration, fs) = (0.04, 2000.0);
    let direct = simulate(&sys, &opts(1e-6, duration, fs), &mut |_| true).unwrap();
    let reference = simulate(&sys, &opts(1e-11, duration, fs), &mut |_| true).unwrap();
    // simulate's own error at 1e-6
    let own = err(
        &(1..=80).map(|k| CH.iter().map(|c| direct.get(c).unwrap().data[k]).collect()).collect::<Vec<_>>(),
        &reference,
    );
    // pieces of 0.5 ms, and of irregular sizes (0.5 ms split in 3 unequal parts)
    for split in [1usize, 3] {
        let mut s = Session::new(sys.clone(), &opts(1e-6, duration, fs)).unwrap();
        let names: Vec<String> = CH.iter().map(|c| c.to_string()).collect();
        let mut rows = vec![];
        for k in 1..=80 {
            let (t0, t1) = ((k - 1) as f64 / fs, k as f64 / fs);
            for j in 1..=split {
                let f = [0.0, 0.17, 0.61, 1.0][if split == 1 { 3 } else { j }];
                s.advance_to(if f == 1.0 { t1 } else { t0 + f * (t1 - t0) }).unwrap();
            }
            assert_eq!(s.time(), k as f64 / fs);
            rows.push(s.values(&names).unwrap());
        }
        let e = err(&rows, &direct);
        for c in 0..CH.len() {
            assert!(e[c] <= 2.0 * own[c] + 1e-12, "{}: {} against own error {}", CH[c], e[c], own[c]);
        }
    }
}

#[test]
fn inputs_are_listed_and_checked() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, None));
    let names: Vec<String> = Input::all(&sys).into_iter().map(|i| i.name).collect();
    assert_eq!(names, ["motor.speed_command", "generator.load_resistance"]);
    let mut s = Session::new(sys.clone(), &opts(1e-6, 0.01, 1000.0)).unwrap();
    match s.set_input("motor.torque", 1.0) {
        Err(EmptError::Integration(IntegrationError::InvalidOption { field, allowed, .. })) => {
            assert_eq!(field, "inputs");
            assert!(allowed.contains("motor.speed_command"), "{allowed}");
        }
        other => panic!("{other:?}"),
    }
    match s.set_input("generator.load_resistance", f64::NAN) {
        Err(EmptError::Integration(IntegrationError::InvalidOption { field, .. })) => {
            assert_eq!(field, "generator.load_resistance")
        }
        other => panic!("{other:?}"),
    }
    // the model's own value: nothing changes
    let r = Input::find(&sys, "generator.load_resistance").unwrap().start;
    s.set_input("generator.load_resistance", r).unwrap();
    assert!(s.advance_to(-1.0).is_err());
}

#[test]
fn a_speed_source_speed_step_keeps_the_driven_inertia_continuous_and_rings_as_the_closed_form() {
    // a speed source at 600 rpm drives an inertia through a damped shaft (no load: no twist);
    // at t0 its speed steps by dw. The inertia's speed is continuous there, and after it
    // e = theta_s - theta_b obeys e'' + (c/J) e' + (k/J) e = 0 with e(t0) = 0, e'(t0) = dw, so
    // speed_b = w2 - dw exp(-zeta w tau) (cos(wd tau) - zeta w / wd sin(wd tau))
    let (j, k, c): (f64, f64, f64) = (0.005, 1.0e4, 0.5);
    let v = serde_json::json!({"components": [
        {"type": "speed_source", "name": "drive", "speed": {"kind": "constant", "rpm": 600.0}},
        {"type": "inertia", "name": "b", "inertia": j},
        {"type": "coupling", "name": "shaft", "between": ["drive", "b"], "stiffness": k, "damping": c}]});
    let sys = common::build(&v);
    let input =
        Input::all(&sys).into_iter().find(|i| i.name == "drive.speed_command").expect("the source's speed is an input");
    assert_eq!(input.unit, "rad/s");
    let w1 = 600.0 * std::f64::consts::PI / 30.0;
    assert!((input.start - w1).abs() < 1e-12);
    let o = SimOptions { duration: 1.0, fs: 1000.0, rtol: 1e-10, settle: 0.0, ..Default::default() };
    let mut s = Session::new(sys, &o).unwrap();
    let names = vec!["b.speed".to_string(), "drive.speed".to_string()];
    let t0 = 0.1;
    s.advance_to(t0).unwrap();
    let before = s.values(&names).unwrap();
    assert!((before[0] - w1).abs() < 1e-9, "{before:?}");
    let dw = 10.0;
    s.set_input("drive.speed_command", w1 + dw).unwrap();
    let after = s.values(&names).unwrap();
    assert!((after[0] - before[0]).abs() < 1e-12, "the inertia's speed jumped: {before:?} -> {after:?}");
    assert!((after[1] - (w1 + dw)).abs() < 1e-12);
    let w = (k / j).sqrt();
    let zeta = c / (2.0 * (k * j).sqrt());
    let wd = w * (1.0 - zeta * zeta).sqrt();
    let mut worst: f64 = 0.0;
    for i in 1..=200 {
        let tau = i as f64 * 1e-3;
        s.advance_to(t0 + tau).unwrap();
        let got = s.values(&names).unwrap()[0];
        let want = w1 + dw - dw * (-zeta * w * tau).exp() * ((wd * tau).cos() - zeta * w / wd * (wd * tau).sin());
        worst = worst.max((got - want).abs());
    }
    assert!(worst < 1e-6 * dw, "largest error {worst} rad/s of a {dw} rad/s step");
    // out of range: a typed error naming the input
    match s.set_input("drive.speed_command", f64::NAN) {
        Err(EmptError::Integration(IntegrationError::InvalidOption { field, .. })) => {
            assert_eq!(field, "drive.speed_command")
        }
        other => panic!("{other:?}"),
    }
}
