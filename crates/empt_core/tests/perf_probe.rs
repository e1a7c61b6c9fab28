mod common;
use empt_core::dynamics::Dynamics;
use empt_core::integrate::initial_state;
#[test]
#[ignore]
fn rhs_cost() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    let y = initial_state(&sys).unwrap();
    let mut dy = Dynamics::new(&sys);
    dy.set_modes(0.0, &y);
    let mut yd = vec![0.0; y.len()];
    let n: u32 = std::env::var("PROBE_N").ok().and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let t0 = std::time::Instant::now();
    for i in 0..n { dy.rhs(i as f64 * 1e-9, &y, &mut yd); }
    println!("rhs {:?} per call", t0.elapsed() / n);
    let t0 = std::time::Instant::now();
    let mut s = 0.0;
    for i in 0..n { s += dy.predict_event(i as f64 * 1e-9, &y, &yd, 1e-5); }
    println!("predict {:?} per call {s}", t0.elapsed() / n);
    let t0 = std::time::Instant::now();
    let mut c = 0;
    for i in 0..n { if dy.check_step(i as f64 * 1e-9, &y, i as f64 * 1e-9 + 1e-6, &y) == empt_core::dynamics::Crossing::None { c += 1; } }
    println!("check {:?} per call {c}", t0.elapsed() / n);
}
