//! One simulation of a model description (the core's JSON), for profilers that count
//! instructions (`valgrind --tool=callgrind`), and the eigenvalues of the linearised system
//! (what limits an explicit step).
//!
//!     python -c "import empt; print(empt.testbed('I', fault=empt.ToothFault(stage=2, \
//!         gear='annulus', stiffness_drop=2e7)).to_json())" > /tmp/testbed.json
//!     cargo build --release -p empt_core --example profile_run
//!     valgrind --tool=callgrind target/release/examples/profile_run /tmp/testbed.json 0.2 1e-3
//!     target/release/examples/profile_run /tmp/testbed.json --eig
use empt_core::dynamics::Dynamics;
use empt_core::integrate::{initial_state, simulate, Method, SimOptions};
use empt_core::model::System;
use empt_core::spec::ModelSpec;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).ok_or("usage: profile_run MODEL.json [DURATION [RTOL]] | MODEL.json --eig")?;
    let sys = System::build(&ModelSpec::from_json(&std::fs::read_to_string(path)?)?)?;
    if args.get(2).map(String::as_str) == Some("--eig") {
        return eigenvalues(&sys);
    }
    let duration: f64 = args.get(2).map_or(Ok(1.0), |s| s.parse())?;
    let rtol: f64 = args.get(3).map_or(Ok(1e-3), |s| s.parse())?;
    let channels = ["stage2.ring_planet1.force", "generator.i_abc"].iter().map(|s| s.to_string()).collect();
    let opts = SimOptions {
        duration,
        fs: 50_000.0,
        method: std::env::var("EMPT_METHOD").map_or(Ok(Method::Dopri5), |m| Method::parse(&m))?,
        rtol,
        channels: Some(channels),
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let out = simulate(&sys, &opts, &mut |_| true)?;
    println!("{:.4} s wall, {:?}", t.elapsed().as_secs_f64(), out.stats);
    Ok(())
}

/// The largest eigenvalues of the Jacobian at the steady state (finite differences, modes held).
fn eigenvalues(sys: &System) -> Result<(), Box<dyn std::error::Error>> {
    let y0 = initial_state(sys)?;
    let n = y0.len();
    let mut dy = Dynamics::new(sys);
    dy.set_modes(0.0, &y0);
    let (mut f0, mut f) = (vec![0.0; n], vec![0.0; n]);
    dy.rhs(0.0, &y0, &mut f0);
    let mut jac = nalgebra::DMatrix::<f64>::zeros(n, n);
    for c in 0..n {
        let mut y = y0.clone();
        let h = 1e-7 * (1.0 + y[c].abs());
        y[c] += h;
        dy.rhs(0.0, &y, &mut f);
        for r in 0..n {
            jac[(r, c)] = (f[r] - f0[r]) / h;
        }
    }
    let mut ev: Vec<_> = jac.complex_eigenvalues().iter().map(|z| (z.norm(), z.re, z.im)).collect();
    ev.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (norm, re, im) in ev.iter().take(8) {
        println!("|lambda| {norm:.0} 1/s (re {re:.1}, im {im:.1}): DOPRI5 step limit ~ {:.1} us", 3.3e6 / norm);
    }
    Ok(())
}
