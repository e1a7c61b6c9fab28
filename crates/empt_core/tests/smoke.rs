mod common;
use empt_core::integrate::{simulate, Method, SimOptions};

#[test]
fn smoke() {
    let sys = common::build(&common::testbed_json(600.0, 12.1, Some(common::annulus_crack())));
    println!("dofs {} states {} kappa {:?}", sys.dofs.len(), sys.n_states, sys.kappa);
    for m in [Method::Dopri5, Method::GAlpha { rho_inf: 0.9 }] {
        let opts = SimOptions { duration: 0.2, fs: 50000.0, method: m, channels: Some(vec!["generator.speed".into(), "generator.torque".into(), "generator.i_q".into(), "stage2.ring_planet1.force".into()]), ..Default::default() };
        let t0 = std::time::Instant::now();
        let out = simulate(&sys, &opts, &mut |_| true).unwrap();
        println!("{:?} {:?} {:?}", m, t0.elapsed(), out.stats);
        for c in &out.channels { let d = &c.data; let n = d.len(); println!("{} first {} last {} min {} max {}", c.name, d[0], d[n-1], d.iter().cloned().fold(f64::INFINITY, f64::min), d.iter().cloned().fold(-f64::INFINITY, f64::max)); }
    }
}
