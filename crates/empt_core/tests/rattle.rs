//! Gear rattle (thesis Ch. 4): drag laws, threshold, analytic RMS, closed-form impact and
//! impact statistics, each against an independent value (hand arithmetic in the comments, or
//! an independent RK4 integration of the same ODE).

use empt_core::drag::{immersed_area, walther_viscosity, ChurningGear, DragModel, Lubricant, PalmgrenBearing};
use empt_core::error::{EmptError, ModelError, SignalError};
use empt_core::rattle::*;
use std::f64::consts::PI;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

fn field_of(e: EmptError) -> String {
    match e {
        EmptError::Model(ModelError::InvalidParameter { field, .. }) => field,
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

const RPM800: f64 = 800.0 * PI / 30.0; // 83.7758 rad/s

fn oil_20cst() -> Lubricant {
    Lubricant { viscosity: Some(20e-6), ..Lubricant::default() }
}

// ------------------------------------------------------------------ lubricant

#[test]
fn walther_passes_through_its_catalogue_points() {
    assert!(close(walther_viscosity(68e-6, 8.7e-6, 40.0), 68e-6, 1e-12));
    assert!(close(walther_viscosity(68e-6, 8.7e-6, 100.0), 8.7e-6, 1e-12));
}

#[test]
fn walther_at_70c_for_iso_vg68() {
    // Z = log10 log10(nu + 0.7): Z(68) = 0.26570, Z(8.7) = -0.01125; B = 0.27695 /
    // (log10 373.15 - log10 313.15 = 0.076142) = 3.62440, A = 0.26570 + 3.62440 x 2.49575 =
    // 9.30970; Z(343.15 K) = 9.30970 - 3.62440 x 2.53548 = 0.11025 -> nu = 10^10^0.11025 - 0.7
    // = 20.12 cSt
    let nu = Lubricant::default().kinematic_viscosity();
    assert!(close(nu, 20.123e-6, 2e-4), "{nu}");
}

#[test]
fn density_at_70c() {
    // 880 (1 - 6.4e-4 x 55) = 849.024
    assert!(close(Lubricant::default().density(), 849.024, 1e-12));
}

// ------------------------------------------------------------------ Palmgren (4.1)

#[test]
fn palmgren_two_6206_at_800rpm() {
    let m = DragModel::Palmgren(PalmgrenBearing { oil: oil_20cst(), ..Default::default() });
    // nu n = 20 x 800 = 16000 >= 2000: M0 = 1e-7 x 2 x 16000^(2/3) (634.96) x 46^3 (97336)
    // = 12.3609 N.mm; f1 = 0.0005 (10/11200)^0.55 = 1.0517e-5, M1 = f1 x 10 x 46 = 0.004838
    // N.mm; two bearings: 2 x 12.3657 N.mm = 0.0247315 N.m
    assert!(close(m.torque(RPM800), 0.0247315, 1e-5), "{}", m.torque(RPM800));
}

#[test]
fn palmgren_low_speed_branch() {
    let m = DragModel::Palmgren(PalmgrenBearing { oil: oil_20cst(), ..Default::default() });
    // 1 rad/s = 9.549 rpm, nu n = 191 < 2000: M0 = 1e-7 x 2 x 2000^(2/3) (158.74) x 97336
    // = 3.0902 N.mm, + M1 0.004838 -> x2 = 6.1901e-3 N.m
    assert!(close(m.torque(1.0), 6.19013e-3, 1e-5));
}

#[test]
fn drag_opposes_rotation_and_is_continuous_through_rest() {
    for m in [
        DragModel::default_palmgren(),
        DragModel::default_churning(),
        DragModel::Coulomb { torque: 0.1, smoothing_speed: 0.1 },
    ] {
        for w in [0.5, 10.0, 83.0, 300.0] {
            assert!(m.torque(w) > 0.0);
            assert_eq!(m.torque(-w), -m.torque(w));
        }
        assert_eq!(m.torque(0.0), 0.0);
        // linear ramp below the smoothing speed: T(0.05) = T(0.1) / 2
        assert!(close(m.torque(0.05), 0.5 * m.torque(0.1), 1e-12));
        assert!(m.dtorque(0.0).is_finite() && m.dtorque(0.0) > 0.0);
    }
}

#[test]
fn viscous_derivative_is_its_coefficient() {
    let m = DragModel::Viscous { coefficient: 2.5e-4 };
    assert_eq!(m.dtorque(3.0), 2.5e-4);
    assert!(close(m.torque(4.0), 1e-3, 1e-15));
}

// ------------------------------------------------------------------ churning (4.2-4.3)

#[test]
fn wetted_area_of_the_rig_wheel() {
    // r = 0.05, h = 0.03: cos(theta) = 0.4, theta = 1.159279, sin = 0.916515;
    // 2 x 0.0025 x (1.159279 - 0.366606) = 3.96337e-3 (faces) + 2 x 1.159279 x 0.05 x 0.015
    // = 1.73892e-3 (rim) -> 5.70229e-3 m^2
    assert!(close(immersed_area(0.05, 0.015, 0.03), 5.70229e-3, 1e-5));
    // half immersed: two half discs + half the rim: pi r^2 + pi r b
    assert!(close(immersed_area(0.05, 0.015, 0.05), PI * 0.0025 + PI * 0.05 * 0.015, 1e-12));
}

#[test]
fn churning_of_the_rig_wheel_at_800rpm() {
    let m = DragModel::Churning(ChurningGear { oil: oil_20cst(), ..Default::default() });
    // rho = 849.024, w = 83.7758: 0.5 rho w^2 r^3 = 0.5 x 849.024 x 7018.39 x 1.25e-4 = 372.43;
    // Re = w r^2 / nu = 10472.0, Fr = w^2 r / g = 35.784;
    // C_m = 1.36 x 0.3^0.45 (0.58172) x 1 x 10472^-0.21 (0.143059) x 35.784^-0.6 (0.116956)
    // = 0.0132369; T = 372.43 x 5.70229e-3 x 0.0132369 = 0.0281133 N.m
    assert!(close(m.torque(RPM800), 0.0281133, 1e-5), "{}", m.torque(RPM800));
}

#[test]
fn churning_grows_as_w_to_the_0_59() {
    // T ~ w^2 Re^-0.21 Fr^-0.6 ~ w^(2 - 0.21 - 1.2) = w^0.59
    let m = DragModel::default_churning();
    assert!(close(m.torque(200.0) / m.torque(100.0), 2f64.powf(0.59), 1e-12));
}

#[test]
fn bearing_and_churning_are_comparable_at_idle() {
    // thesis Fig 4.8a: "comparable under idling conditions"
    let (b, c) = (DragModel::default_palmgren().torque(RPM800), DragModel::default_churning().torque(RPM800));
    assert!(b / c > 0.5 && b / c < 2.0, "{b} {c}");
}

#[test]
fn drag_parameters_are_validated() {
    let bad = DragModel::Churning(ChurningGear { immersion_depth: Some(-1e-3), ..Default::default() });
    assert_eq!(field_of(bad.validate("wheel_drag.model").unwrap_err().into()), "wheel_drag.model.immersion_depth");
    let bad = DragModel::Palmgren(PalmgrenBearing { mean_diameter: 0.0, ..Default::default() });
    assert_eq!(field_of(bad.validate("d").unwrap_err().into()), "d.mean_diameter");
    let bad = DragModel::Palmgren(PalmgrenBearing {
        oil: Lubricant { viscosity_100c: 90e-6, ..Lubricant::default() },
        ..Default::default()
    });
    assert_eq!(field_of(bad.validate("d").unwrap_err().into()), "d.oil.viscosity_100c");
}

#[test]
fn drag_kinds_deserialise_with_defaults() {
    let m: DragModel = serde_json::from_str(r#"{"kind":"palmgren"}"#).unwrap();
    assert_eq!(m, DragModel::default_palmgren());
    let m: DragModel = serde_json::from_str(r#"{"kind":"churning","oil":{"temperature":40}}"#).unwrap();
    let DragModel::Churning(ChurningGear { oil, .. }) = &m else { panic!() };
    assert!(close(oil.kinematic_viscosity(), 68e-6, 1e-12));
    assert!(serde_json::from_str::<DragModel>(r#"{"kind":"churning","depth":0.1}"#).is_err());
}

// ------------------------------------------------------------------ threshold (4.8)

#[test]
fn critical_deceleration_hand_values() {
    // equal radii: 0.0531 / 1.16e-3 = 45.7759 rad/s^2
    assert!(close(critical_deceleration(0.047, 0.047, 1.16e-3, 0.0531).unwrap(), 45.7759, 1e-5));
    // r_bw = 2 r_bp: twice that
    assert!(close(critical_deceleration(0.03, 0.06, 1.16e-3, 0.0531).unwrap(), 91.5517, 1e-5));
}

#[test]
fn verdict_from_the_fluctuation() {
    // 12.57 rad/s at order 3 of 83.78 rad/s: 12.57 x 3 x 83.78 = 3159.34 rad/s^2
    let a = fluctuation_deceleration(83.78, 12.57, 3.0).unwrap();
    assert!(close(a, 3159.3438, 1e-9));
    assert_eq!(rattle_check(45.78, a).unwrap().verdict, Verdict::Rattle);
    assert_eq!(rattle_check(45.78, 40.0).unwrap().verdict, Verdict::NoRattle);
    assert!(close(rattle_check(50.0, 100.0).unwrap().ratio, 2.0, 1e-15));
}

#[test]
fn bad_parameters_are_typed_errors() {
    assert_eq!(field_of(critical_deceleration(0.047, 0.047, 0.0, 0.05).unwrap_err()), "wheel_inertia");
    assert_eq!(field_of(critical_deceleration(0.047, 0.047, 1e-3, -0.05).unwrap_err()), "drag_torque");
    let p = MeshImpact {
        mesh_stiffness: 2.4e8,
        half_backlash: -50e-6,
        wheel_inertia: 1.16e-3,
        base_radius_wheel: 0.047,
        zeta: 0.06,
    };
    assert_eq!(field_of(p.rms_indicator(1.0).unwrap_err()), "half_backlash");
    assert_eq!(field_of(contact_intervals(&[0.0, 1.0], &[0.0, 0.0], -1e-6).unwrap_err()), "half_backlash");
    assert_eq!(field_of(MeshImpact { zeta: 1.5, half_backlash: 5e-5, ..p }.rms_indicator(1.0).unwrap_err()), "zeta");
    assert_eq!(field_of(mesh_damping_from_zeta(2.4e8, 1.16e-3, 0.047, -0.1).unwrap_err()), "zeta");
    assert_eq!(field_of(base_radius(4e-3, 25, 90.0).unwrap_err()), "pressure_angle");
}

#[test]
fn clutch_transmissibility_hand_value() {
    // k = 1000, c = 0, J = 8.16e-3, W = 251.33: 1000 / |1000 - 8.16e-3 x 63168.1| = 1000/484.55
    // = 2.06377
    assert!(close(clutch_transmissibility(1000.0, 0.0, 8.16e-3, 251.327).unwrap(), 2.06377, 1e-4));
    // static: 1
    assert!(close(clutch_transmissibility(1000.0, 3.0, 8.16e-3, 0.0).unwrap(), 1.0, 1e-15));
}

// ------------------------------------------------------------------ analytic RMS (4.17-4.19)

fn reference_mesh() -> MeshImpact {
    MeshImpact {
        mesh_stiffness: 2.4e8,
        half_backlash: 50e-6,
        wheel_inertia: 1.16e-3,
        base_radius_wheel: base_radius(4e-3, 25, 20.0).unwrap(),
        zeta: 0.06,
    }
}

#[test]
fn rig_geometry_hand_values() {
    // r_b = 4e-3 x 25 x cos 20 / 2 = 0.0469846; c_g = 2 x 0.06 x sqrt(2.4e8 x 1.16e-3) / r_b
    // = 0.12 x 527.636 / 0.0469846 = 1347.60 N.s/m; w_n = sqrt(2.4e8 x 0.0469846^2 / 1.16e-3)
    // = 21371.4 rad/s
    let p = reference_mesh();
    assert!(close(p.base_radius_wheel, 0.0469846, 1e-6));
    assert!(close(p.mesh_damping(), 1347.597, 1e-6));
    assert!(close(mesh_damping_from_zeta(2.4e8, 1.16e-3, p.base_radius_wheel, 0.06).unwrap(), 1347.597, 1e-6));
    assert!(close(zeta_from_mesh_damping(1347.597, 2.4e8, 1.16e-3, p.base_radius_wheel).unwrap(), 0.06, 1e-6));
    assert!(close(p.natural_frequency(), 21371.37, 1e-6));
}

#[test]
fn thesis_damping_function_hand_value() {
    // (1 - e^{-0.376991}) (1 + 4 x 0.06^4) / (4 pi 0.06) = 0.314080 x 1.0000518 / 0.753982
    // = 0.416580
    assert!(close(damping_function(0.06, RmsFormula::Thesis).unwrap(), 0.416580, 1e-5));
}

#[test]
fn damping_function_tends_to_one_half_without_damping() {
    // mean of sin^2 over half a period = 1/2; both forms are continuous there
    assert_eq!(damping_function(0.0, RmsFormula::Exact).unwrap(), 0.5);
    assert!(close(damping_function(1e-6, RmsFormula::Thesis).unwrap(), 0.5, 1e-5));
    assert!(close(damping_function(1e-6, RmsFormula::Exact).unwrap(), 0.5, 1e-5));
}

#[test]
fn rms_indicator_scales_as_sqrt_kg_b_over_iw() {
    let p = reference_mesh();
    let r0 = p.rms_indicator(1.0).unwrap();
    for f in [1.0 / 3.0, 2.0 / 3.0, 4.0 / 3.0, 5.0 / 3.0] {
        let k = MeshImpact { mesh_stiffness: f * p.mesh_stiffness, ..p }.rms_indicator(1.0).unwrap();
        let b = MeshImpact { half_backlash: f * p.half_backlash, ..p }.rms_indicator(1.0).unwrap();
        let i = MeshImpact { wheel_inertia: f * p.wheel_inertia, ..p }.rms_indicator(1.0).unwrap();
        assert!(close(k / r0, f.sqrt(), 1e-12));
        assert!(close(b / r0, f.sqrt(), 1e-12));
        assert!(close(i / r0, 1.0 / f.sqrt(), 1e-12));
    }
    // damping: the thesis says RMS falls as zeta rises over 0.01..0.10
    let mut last = f64::INFINITY;
    for z in [0.02, 0.04, 0.06, 0.08, 0.10] {
        let r = MeshImpact { zeta: z, ..p }.rms_indicator(1.0).unwrap();
        assert!(r < last);
        last = r;
    }
}

/// RK4 of `m e'' + c e' + k e = m a0`, e(0) = 0, e'(0) = v; returns samples (t, e, e', force).
fn rk4_impact(m: f64, k: f64, c: f64, v: f64, a0: f64, t_end: f64, n: usize) -> Vec<(f64, f64, f64, f64)> {
    let f = |e: f64, de: f64| (de, a0 - (k * e + c * de) / m);
    let h = t_end / n as f64;
    let (mut e, mut de) = (0.0, v);
    let mut out = vec![(0.0, e, de, k * e + c * de)];
    for i in 0..n {
        let (k1e, k1v) = f(e, de);
        let (k2e, k2v) = f(e + 0.5 * h * k1e, de + 0.5 * h * k1v);
        let (k3e, k3v) = f(e + 0.5 * h * k2e, de + 0.5 * h * k2v);
        let (k4e, k4v) = f(e + h * k3e, de + h * k3v);
        e += h / 6.0 * (k1e + 2.0 * k2e + 2.0 * k3e + k4e);
        de += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        out.push(((i + 1) as f64 * h, e, de, k * e + c * de));
    }
    out
}

#[test]
fn exact_rms_matches_a_numerical_integration() {
    let p = reference_mesh();
    let v_d = 0.1;
    let osc = ImpactOscillator::single_dof(&p, v_d).unwrap();
    let window = PI / osc.damped_frequency();
    let samples = rk4_impact(osc.mass, osc.stiffness, osc.damping, v_d, 0.0, window, 20_000);
    // wheel tangential acceleration = contact force / m; mean of a^2 by the trapezoid rule
    let a2: Vec<f64> = samples.iter().map(|s| (s.3 / osc.mass).powi(2)).collect();
    let h = window / 20_000.0;
    let integral: f64 = h * (a2.iter().sum::<f64>() - 0.5 * (a2[0] + a2[a2.len() - 1]));
    let rms_tangential = (integral / window).sqrt();
    let exact = p.first_impact_rms(v_d, RmsFormula::Exact).unwrap() * p.base_radius_wheel;
    assert!(close(exact, rms_tangential, 1e-6), "{exact} {rms_tangential}");
    // the thesis's small-zeta form (4.18) is within a few per cent at zeta = 0.06
    let thesis = p.first_impact_rms(v_d, RmsFormula::Thesis).unwrap() * p.base_radius_wheel;
    assert!(close(thesis, rms_tangential, 0.05), "{thesis} {rms_tangential}");
}

#[test]
fn impact_speed_triangle() {
    // 2b = 1e-4 m closed at 148.4 m/s^2: v_d = sqrt(4 x 50e-6 x 148.4) = 0.172279 m/s
    assert!(close(impact_speed_estimate(50e-6, 148.4).unwrap(), 0.172279, 1e-5));
}

// ------------------------------------------------------------------ closed-form impact (4.16)

#[test]
fn closed_form_impact_matches_rk4() {
    let p = reference_mesh();
    // two-DOF equivalent mass, with a free relative acceleration pushing into the flank
    let osc = ImpactOscillator::two_dof(
        7.0e-3,
        p.base_radius_wheel,
        1.16e-3,
        p.base_radius_wheel,
        2.4e8,
        p.mesh_damping(),
        0.15,
        140.0,
    )
    .unwrap();
    let t_end = 1.5 * PI / osc.damped_frequency();
    for (t, e, de, force) in
        rk4_impact(osc.mass, osc.stiffness, osc.damping, 0.15, 140.0, t_end, 30_000).into_iter().step_by(500)
    {
        let s = osc.state(t);
        assert!((s.penetration - e).abs() < 1e-9 * 1e-5 + 1e-8 * 7e-6, "t={t}");
        assert!((s.rate - de).abs() < 1e-8 * 0.15);
        assert!((s.force - force).abs() < 1e-7 * 1.5e3);
    }
}

#[test]
fn undamped_impact_conserves_energy() {
    // c = 0, a0 = 0: separation after exactly half a period pi/w_n, exit speed = -v_d
    let osc = ImpactOscillator::new(0.5, 2.4e8, 0.0, 0.2, 0.0).unwrap();
    let t1 = osc.separation_time().unwrap();
    assert!(close(t1, PI / (2.4e8f64 / 0.5).sqrt(), 1e-9));
    assert!(close(osc.state(t1).rate, -0.2, 1e-6));
    // peak penetration: k e^2 / 2 = m v^2 / 2 -> e = v sqrt(m/k) = 0.2 x 4.5644e-5 = 9.1287e-6
    assert!(close(osc.state(0.5 * t1).penetration, 9.12871e-6, 1e-5));
}

#[test]
fn damped_impact_separates_before_half_period() {
    // with damping the force k e + c e' reaches zero while e > 0 (e' < 0): before pi/w_d
    let p = reference_mesh();
    let osc = ImpactOscillator::single_dof(&p, 0.1).unwrap();
    let t1 = osc.separation_time().unwrap();
    assert!(t1 < PI / osc.damped_frequency());
    assert!(osc.state(t1).force.abs() < 1e-9 * 1e3);
    assert!(osc.state(t1).penetration > 0.0);
    // the penetration itself returns to zero later, at about pi/w_d: for small zeta the
    // homogeneous solution e ~ e^{-sigma t} sin(w_d t) vanishes exactly at pi/w_d (a0 = 0)
    let t2 = osc.exit_time().unwrap();
    assert!(t2 > t1);
    assert!(close(t2, PI / osc.damped_frequency(), 1e-9));
}

// ------------------------------------------------------------------ impact statistics

fn series(n: usize, t_end: f64, f: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..n).map(|i| t_end * i as f64 / (n - 1) as f64).collect();
    let x = t.iter().map(|&t| f(t)).collect();
    (t, x)
}

#[test]
fn classification_of_synthetic_dte() {
    let b = 50e-6;
    let w = 2.0 * PI * 40.0;
    // inside the backlash throughout
    let (t, xi) = series(20_001, 0.1, |t| 30e-6 * (w * t).sin());
    assert_eq!(classify(&contact_intervals(&t, &xi, b).unwrap(), 0.0), ImpactClass::None);
    // permanently in front contact: no impact either
    let (t, xi) = series(20_001, 0.1, |t| 60e-6 + 5e-6 * (w * t).sin());
    let iv = contact_intervals(&t, &xi, b).unwrap();
    assert_eq!(iv.len(), 1);
    assert!(!iv[0].entered && !iv[0].closed);
    assert_eq!(classify(&iv, 0.0), ImpactClass::None);
    // front flank only
    let (t, xi) = series(20_001, 0.1, |t| 40e-6 + 30e-6 * (w * t).sin());
    assert_eq!(classify(&contact_intervals(&t, &xi, b).unwrap(), 0.0), ImpactClass::SingleSided);
    // both flanks
    let (t, xi) = series(20_001, 0.1, |t| 80e-6 * (w * t).sin());
    assert_eq!(classify(&contact_intervals(&t, &xi, b).unwrap(), 0.0), ImpactClass::DoubleSided);
}

#[test]
fn contact_events_are_located() {
    // xi = A sin(w t), A = 2b: front contact from asin(1/2)/w = (pi/6)/w to (5 pi/6)/w, back
    // contact from (7 pi/6)/w to (11 pi/6)/w
    let (b, w) = (50e-6, 2.0 * PI * 40.0);
    let (t, xi) = series(100_001, 1.0 / 40.0, |t| 2.0 * b * (w * t).sin());
    let iv = contact_intervals(&t, &xi, b).unwrap();
    assert_eq!(iv.len(), 2);
    let expect = [(1, PI / 6.0, 5.0 * PI / 6.0), (-1, 7.0 * PI / 6.0, 11.0 * PI / 6.0)];
    for (c, (flank, a0, a1)) in iv.iter().zip(expect) {
        assert_eq!(c.flank, flank);
        assert!(c.entered && c.closed);
        // linear interpolation error ~ h^2 curvature: well below 1e-8 s at this sampling
        assert!((c.t_enter - a0 / w).abs() < 1e-8, "{} {}", c.t_enter, a0 / w);
        assert!((c.t_exit - a1 / w).abs() < 1e-8);
    }
}

#[test]
fn bounces_group_with_their_first_impact() {
    let c = |flank, t0: f64, t1: f64| ContactInterval { flank, t_enter: t0, t_exit: t1, entered: true, closed: true };
    // front impact with two bounces, a back impact, a front impact after a long flight
    let iv = [c(1, 0.0, 1.0), c(1, 1.1, 1.5), c(1, 1.6, 1.8), c(-1, 5.0, 5.5), c(1, 9.0, 9.4), c(1, 20.0, 20.3)];
    let g = impact_groups(&iv, 0.0, 2.0).unwrap();
    assert_eq!(g.len(), 4);
    assert_eq!((g[0].contacts, g[0].t_end), (3, 1.8));
    assert_eq!((g[1].flank, g[1].contacts), (-1, 1));
    assert_eq!(g[3].first.t_enter, 20.0); // 10.6 s of flight >= 2 s: a new first impact
}

#[test]
fn window_rms_is_exact_for_piecewise_linear_signals() {
    // a = t on [0, 1]: RMS over [0, 1] = sqrt(1/3); over [0.5, 1] = sqrt((1 - 1/8)/3 / 0.5)
    let (t, a) = series(11, 1.0, |t| t);
    assert!(close(window_rms(&t, &a, &[(0.0, 1.0)]).unwrap(), (1.0f64 / 3.0).sqrt(), 1e-12));
    assert!(close(window_rms(&t, &a, &[(0.5, 1.0)]).unwrap(), (0.875f64 / 1.5).sqrt(), 1e-12));
    assert!(close(window_rms(&t, &a, &[(0.55, 1.0)]).unwrap(), ((1.0 - 0.55f64.powi(3)) / 3.0 / 0.45).sqrt(), 1e-12));
    // sine over whole periods: 1/sqrt(2)
    let (t, a) = series(100_001, 1.0, |t| (2.0 * PI * 5.0 * t).sin());
    assert!(close(window_rms(&t, &a, &[(0.0, 0.2), (0.4, 0.6)]).unwrap(), 0.5f64.sqrt(), 1e-6));
}

#[test]
fn array_errors_are_typed() {
    let e = contact_intervals(&[0.0, 1.0, 2.0], &[0.0, 1.0], 1e-6).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::WrongLength { expected: 3, found: 2, .. })));
    let e = contact_intervals(&[0.0, 2.0, 1.0], &[0.0, 1.0, 0.0], 1e-6).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::NonMonotonic { index: 2, .. })));
    let e = contact_intervals(&[0.0, 1.0], &[0.0, f64::NAN], 1e-6).unwrap_err();
    assert!(matches!(e, EmptError::Signal(SignalError::NonFinite { index: 1, .. })));
}

#[test]
fn statistics_of_a_synthetic_double_sided_record() {
    // xi = 2b sin(w t) with accel = 1 inside contacts and 0 outside: the first-impact RMS is 1,
    // the whole-record contact fraction 2/3
    let (b, w) = (50e-6, 2.0 * PI * 40.0);
    let (t, xi) = series(200_001, 0.1, |t| 2.0 * b * (w * t).sin());
    let accel: Vec<f64> = xi.iter().map(|x| if x.abs() > b { 1.0 } else { 0.0 }).collect();
    let s = rattle_statistics(&t, &xi, &accel, b, 0.0, 1e-3, f64::INFINITY).unwrap();
    assert_eq!(s.class, ImpactClass::DoubleSided);
    assert_eq!((s.impacts_front, s.impacts_back), (4, 4));
    assert_eq!(s.groups.len(), 8);
    assert!(close(s.rms_first_impact, 1.0, 1e-3));
}

// ------------------------------------------------------------------ rig from a description

const RIG: &str = r#"{"name":"rattle rig","components":[
 {"type":"speed_source","name":"flywheel","speed":{"kind":"constant","rpm":800},"fluctuation":12.57,"fluctuation_order":3.0},
 {"type":"coupling","name":"clutch","between":["flywheel","gears.pinion"],"stiffness":1000.0,"damping":0.0},
 {"type":"spur","name":"gears","teeth_pinion":25,"teeth_wheel":25,"base_radius_pinion":0.0469846,"base_radius_wheel":0.0469846,
  "inertia_pinion":7.0e-3,"inertia_wheel":1.16e-3,"mesh":{"stiffness":{"kind":"constant","k":2.4e8},"damping":1347.597,"half_backlash":50e-6}},
 {"type":"drag","name":"wheel_bearings","port":"gears.wheel","model":{"kind":"coulomb","torque":0.02}},
 {"type":"drag","name":"wheel_churning","port":"gears.wheel","model":{"kind":"viscous","coefficient":3.0e-4}}
]}"#;

#[test]
fn rig_quantities_from_a_description() {
    let rig = RattleRig::from_json(RIG, None).unwrap();
    // drag at 83.7758 rad/s: 0.02 + 3e-4 x 83.7758 = 0.0451327 N.m; / 1.16e-3 = 38.9075 rad/s^2
    assert!(close(rig.drag_torque(), 0.0451327, 1e-6));
    assert!(close(rig.critical_deceleration().unwrap(), 38.9075, 1e-5));
    assert!(close(rig.zeta(), 0.06, 1e-6));
    // J = 7e-3 + 1.16e-3 = 8.16e-3, W = 3 x 83.7758 = 251.327: |H| = 1000/|1000 - 515.45|
    // = 2.06377; pinion deceleration 12.57 x 251.327 x 2.06377 = 6519.9 rad/s^2
    assert!(close(rig.transmissibility().unwrap(), 2.06377, 1e-4));
    assert!(close(rig.pinion_deceleration().unwrap(), 6519.9, 1e-4));
    assert_eq!(rig.check().unwrap().verdict, Verdict::Rattle);
}

#[test]
fn rig_errors_name_the_problem() {
    let no_source = RIG.replace("speed_source", "inertia").replace(
        r#","speed":{"kind":"constant","rpm":800},"fluctuation":12.57,"fluctuation_order":3.0"#,
        r#","inertia":0.03"#,
    );
    let e = RattleRig::from_json(&no_source, None).unwrap_err();
    assert!(matches!(e, EmptError::Model(ModelError::UnknownComponent { .. })), "{e:?}");
    let e = RattleRig::from_json(RIG, Some("gearz")).unwrap_err();
    assert!(matches!(e, EmptError::Model(ModelError::UnknownComponent { ref name, .. }) if name == "gearz"));
    let neg = RIG.replace("\"half_backlash\":50e-6", "\"half_backlash\":-50e-6");
    assert_eq!(field_of(RattleRig::from_json(&neg, None).unwrap_err()), "gears.mesh.half_backlash");
}

// ------------------------------------------------------------------ one interpretation

/// The Table 4.1 rig with its mesh (and clutch) written in `variant`.
fn table_4_1_rig(mesh: &str, clutch: &str, wheel_extra: &str) -> String {
    format!(
        r#"{{"name":"rig","components":[
 {{"type":"speed_source","name":"flywheel","speed":{{"kind":"constant","rpm":800}},"fluctuation":12.57,"fluctuation_order":3.0}},
 {{"type":"coupling","name":"clutch","between":["flywheel","gears.pinion"],{clutch}}},
 {{"type":"spur","name":"gears","teeth_pinion":25,"teeth_wheel":25,"base_radius_pinion":0.0469846,"base_radius_wheel":0.0469846,
  "inertia_pinion":7.0e-3,"inertia_wheel":1.16e-3,"mesh":{mesh}}}
 {wheel_extra}
]}}"#
    )
}

#[test]
fn rattle_analysis_and_simulator_read_one_mesh() {
    use empt_core::model::{ElementKind, System};
    use empt_core::spec::ModelSpec;
    let r_b = 0.0469846;
    // every way a spec can state stiffness and damping, with and without extra wheel inertia
    // and clutch inertia; (k_bar, zeta) are the independent values each must give
    let k_rect = 1.4e8 + 0.6 * (2.0e8 - 1.4e8); // k_min + (eps - 1)(k_max - k_min)
    let k_table = 0.25 * 2.0e8 + 0.75 * 1.4e8; // time average of the table
    let cases: Vec<(String, f64, Option<f64>)> = vec![
        (r#"{"stiffness":{"kind":"constant","k":2.4e8},"damping_ratio":0.06,"half_backlash":50e-6}"#.into(), 2.4e8, None),
        (r#"{"stiffness":{"kind":"constant","k":2.4e8},"half_backlash":50e-6}"#.into(), 2.4e8, None),
        (r#"{"stiffness":{"kind":"constant","k":2.4e8},"damping":1000.0,"half_backlash":50e-6}"#.into(), 2.4e8, Some(1000.0)),
        (
            r#"{"stiffness":{"kind":"rectangular","k_min":1.4e8,"k_max":2.0e8,"contact_ratio":1.6},"damping_ratio":0.06,"half_backlash":50e-6}"#
                .into(),
            k_rect,
            None,
        ),
        (
            r#"{"stiffness":{"kind":"table","phase":[0.0,0.25],"k":[2.0e8,1.4e8]},"damping_ratio":0.08,"half_backlash":50e-6}"#.into(),
            k_table,
            None,
        ),
    ];
    for (mesh, k_bar, damping) in &cases {
        let zeta_given = if mesh.contains("damping_ratio\":0.08") {
            0.08
        } else if mesh.contains("damping_ratio") {
            0.06
        } else {
            0.05 // the documented default
        };
        for (clutch, i_clutch) in [
            (r#""stiffness":1000.0,"damping":0.0"#, 0.0),
            (r#""stiffness":1000.0,"damping_ratio":0.05,"inertia":2e-3"#, 2e-3),
        ] {
            for (extra, i_extra) in [
                ("", 0.0),
                (
                    r#",{"type":"inertia","name":"hub","inertia":4e-4},{"type":"rigid","name":"key","between":["gears.wheel","hub"]}"#,
                    4e-4,
                ),
            ] {
                let text = table_4_1_rig(mesh, clutch, extra);
                let spec = ModelSpec::from_json(&text).unwrap();
                let sys = System::build(&spec).unwrap();
                let el = sys.elements.iter().find(|e| e.kind == ElementKind::Mesh).unwrap();
                let rig = RattleRig::from_spec(&spec, None).unwrap();
                let i_w = 1.16e-3 + i_extra;
                // independent: c_g = 2 zeta sqrt(k_bar I_w) / r_bw (docs/model.md, gear rattle)
                let c_expected = damping.unwrap_or(2.0 * zeta_given * (k_bar * i_w).sqrt() / r_b);
                assert!(close(el.damping, c_expected, 1e-9), "simulator c_g {} vs {c_expected}: {mesh}", el.damping);
                assert!(close(rig.mesh_damping, c_expected, 1e-9), "rattle c_g {}: {mesh}", rig.mesh_damping);
                assert!(close(rig.mesh_stiffness, *k_bar, 1e-12) && close(el.mean_k, *k_bar, 1e-12));
                assert!(close(rig.inertia_wheel, i_w, 1e-12));
                assert!(close(rig.inertia_pinion, 7.0e-3 + i_clutch / 2.0, 1e-12));
                let zeta_expected = c_expected * r_b / (2.0 * (k_bar * i_w).sqrt());
                assert!(close(rig.zeta(), zeta_expected, 1e-9), "zeta {} vs {zeta_expected}", rig.zeta());
                if damping.is_none() {
                    assert!(close(rig.zeta(), zeta_given, 1e-9));
                }
            }
        }
    }
    // the Table 4.1 reference: zeta 0.06 on k_g 2.4e8, I_w 1.16e-3, r_bw 46.98 mm -> 1347.6 N.s/m
    let rig = RattleRig::from_spec(
        &ModelSpec::from_json(&table_4_1_rig(&cases[0].0, r#""stiffness":1000.0"#, "")).unwrap(),
        None,
    )
    .unwrap();
    assert!((rig.mesh_damping - 1347.6).abs() < 0.05, "{}", rig.mesh_damping);
}
