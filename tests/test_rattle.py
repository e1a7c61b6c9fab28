"""Gear rattle (thesis Ch. 4): rig description, threshold, analytic RMS, impact statistics, CLI.

Every assert checks a number against an independent value: hand arithmetic (in the comments),
a closed form, or a property the physics fixes. Simulation tests wait for ``empt._empt.simulate``.
"""
import argparse
import json
import math

import numpy as np
import pytest

import empt
import empt._empt
import empt.rattle as rattle
from empt.errors import InvalidParameterError, ParseError, WrongLengthError

needs_sim = pytest.mark.skipif(not hasattr(empt._empt, "simulate"), reason="empt._empt.simulate not built yet")

RB = 4e-3 * 25 * math.cos(math.radians(20.0)) / 2  # 0.0469846 m


# ------------------------------------------------------------------ rig description

def test_rig_spec_follows_the_schema():
    rig = rattle.rattle_rig_spec()
    json.dumps(rig)  # plain data
    types = [c["type"] for c in rig["components"]]
    assert types == ["speed_source", "coupling", "spur", "drag", "drag"]
    src, clutch, gears = rig["components"][:3]
    assert src["speed"] == {"kind": "constant", "rpm": 800.0}
    assert src["fluctuation"] == 12.57 and src["fluctuation_order"] == 3.0
    assert clutch["between"] == ["flywheel", "gears.pinion"] and clutch["stiffness"] == 1e3
    assert gears["base_radius_wheel"] == pytest.approx(0.0469846, rel=1e-6)
    # c_g = 2 zeta sqrt(k_g I_w) / r_bw = 0.12 x sqrt(2.4e8 x 1.16e-3) / 0.0469846 = 1347.597
    assert gears["mesh"]["damping"] == pytest.approx(1347.597, rel=1e-6)
    assert gears["mesh"]["half_backlash"] == 50e-6
    assert {c["port"] for c in rig["components"][3:]} == {"gears.wheel"}
    assert rattle.rattle_rig().spec == rig


def test_zeta_held_when_stiffness_changes():
    # c_g ~ sqrt(k_g I_w) at fixed zeta: 4 x k_g -> 2 x c_g
    a = rattle.rattle_rig_spec()["components"][2]["mesh"]["damping"]
    b = rattle.rattle_rig_spec(mesh_stiffness=9.6e8)["components"][2]["mesh"]["damping"]
    assert b / a == pytest.approx(2.0, rel=1e-12)
    assert rattle.analysis(rattle.rattle_rig_spec(mesh_stiffness=9.6e8))["zeta"] == pytest.approx(0.06, rel=1e-12)


def test_unknown_override_is_rejected():
    with pytest.raises(InvalidParameterError) as e:
        rattle.rattle_rig_spec(backlash=1e-5)
    assert e.value.field == "backlash"


# ------------------------------------------------------------------ drag and threshold

def test_drag_torques_of_the_rig_at_800rpm():
    d = rattle.drag_torques(rattle.rattle_rig_spec(), [800 * math.pi / 30])
    # Palmgren, 2 x 6206, nu(70 C) = 20.1232 cSt: nu n = 16099, M0 = 1e-7 x 2 x 16099^(2/3)
    # x 46^3 = 12.4116 N.mm, M1 = 0.0048 N.mm -> 2 x 12.4164 = 0.0248329 N.m
    assert d["wheel_bearings"][0] == pytest.approx(0.0248329, rel=1e-5)
    # churning: Re = 10407.9, Fr = 35.784, C_m = 0.0132552, 0.5 x 849.024 x 7018.39 x 1.25e-4
    # x 5.70229e-3 x C_m = 0.0281496 N.m
    assert d["wheel_churning"][0] == pytest.approx(0.0281496, rel=1e-5)
    assert d["total"][0] == pytest.approx(0.0529825, rel=1e-5)


def test_drag_opposes_rotation():
    d = rattle.drag_torques(rattle.rattle_rig_spec(), [-50.0, 50.0])
    assert d["total"][0] == -d["total"][1] and d["total"][1] > 0


def test_critical_deceleration_of_the_rig():
    # (4.8), equal radii: 0.0529825 / 1.16e-3 = 45.6746 rad/s^2
    assert rattle.critical_deceleration(rattle.rattle_rig_spec()) == pytest.approx(45.6746, rel=1e-5)
    # warmer oil -> thinner -> less drag -> lower threshold
    assert rattle.critical_deceleration(rattle.rattle_rig_spec(oil_temperature=90.0)) < 45.6


def test_reference_run_rattles_and_a_tiny_fluctuation_does_not():
    a = rattle.analysis(rattle.rattle_rig_spec())
    # clutch c = 2 x 0.02 sqrt(1000 x 7e-3) = 0.10583; J = 8.16e-3, W = 251.327 rad/s:
    # |H| = |k + jWc| / |k - J W^2 + jWc| = 2.06131; 12.57 x 251.327 x 2.06131 = 6512.07 rad/s^2
    assert a["transmissibility"] == pytest.approx(2.06131, rel=1e-5)
    assert a["pinion_deceleration"] == pytest.approx(6512.07, rel=1e-5)
    assert a["rattle"]
    quiet = rattle.analysis(rattle.rattle_rig_spec(fluctuation=0.05))
    # 0.05 x 251.327 x 2.06131 = 25.90 < 45.67
    assert quiet["pinion_deceleration"] == pytest.approx(25.903, rel=1e-4)
    assert not quiet["rattle"]


def test_negative_backlash_is_a_typed_error():
    with pytest.raises(InvalidParameterError) as e:
        rattle.analytic_rms(rattle.rattle_rig_spec(half_backlash=-1e-6))
    assert e.value.field == "gears.mesh.half_backlash"
    assert isinstance(e.value, ValueError)


def test_malformed_description_is_a_parse_error():
    rig = rattle.rattle_rig_spec()
    rig["components"][2]["mesh"]["backlash"] = 1.0
    with pytest.raises(ParseError):
        rattle.analysis(rig)


# ------------------------------------------------------------------ analytic RMS (4.17-4.19)

def test_rms_frequencies_of_the_rig():
    a = rattle.analysis(rattle.rattle_rig_spec())
    # w_n = sqrt(2.4e8 x 0.0469846^2 / 1.16e-3) = 21371.37 rad/s; pi / (w_n sqrt(1 - 0.0036))
    assert a["natural_frequency"] == pytest.approx(21371.37, rel=1e-6)
    assert a["first_impact_duration"] == pytest.approx(math.pi / (21371.37 * math.sqrt(1 - 0.0036)), rel=1e-6)
    # (4.19), k_d = 1: sqrt(2 x 50e-6 x 2.4e8 x 0.416580 / 1.16e-3) = 2935.80
    assert a["rms_indicator"] == pytest.approx(2935.80, rel=1e-5)


@pytest.mark.parametrize("parameter,exponent", [("backlash", 0.5), ("stiffness", 0.5), ("inertia", -0.5)])
def test_analytic_study_scales_as_sqrt_kg_b_over_iw(parameter, exponent):
    res = rattle.study(rattle.rattle_rig_spec(), parameter, simulate=False)
    f = np.array(rattle.STUDY_FACTORS)
    np.testing.assert_allclose(res.analytic, f**exponent, rtol=1e-12)
    np.testing.assert_allclose(res.analytic_exact, f**exponent, rtol=1e-12)
    assert np.all(np.isnan(res.simulated))


def test_analytic_damping_study():
    res = rattle.study(rattle.rattle_rig_spec(), "damping", simulate=False)
    np.testing.assert_allclose(res.values, [0.02, 0.04, 0.06, 0.08, 0.10], rtol=1e-12)
    # F(z) = (1 - e^{-2 pi z})(1 + 4 z^4)/(4 pi z): F(0.02) = 0.469855, F(0.06) = 0.416580,
    # F(0.10) = 0.371389 -> sqrt ratios 1.062025, 0.944200
    assert res.analytic[0] == pytest.approx(1.062025, rel=1e-5)
    assert res.analytic[-1] == pytest.approx(0.944200, rel=1e-5)
    assert np.all(np.diff(res.analytic) < 0)


def test_study_rejects_unknown_parameter():
    with pytest.raises(InvalidParameterError):
        rattle.study(rattle.rattle_rig_spec(), "mass", simulate=False)


def test_analytic_rms_triangle_estimate():
    a = rattle.analysis(rattle.rattle_rig_spec())
    # relative deceleration r_b (6512.07 - 45.67) = 0.0469846 x 6466.40 = 303.822 m/s^2,
    # v_d = sqrt(4 x 50e-6 x 303.822) = 0.246505 m/s
    assert a["impact_speed_estimate"] == pytest.approx(0.246505, rel=1e-5)
    # (4.18): v_d / r_b x w_n x sqrt(0.416580) = 0.246505 / 0.0469846 x 21371.37 x 0.645430
    assert rattle.analytic_rms(rattle.rattle_rig_spec()) == pytest.approx(72368.6, rel=1e-5)


# ------------------------------------------------------------------ closed-form impact

def test_undamped_impact_returns_with_the_same_speed():
    # m = I_w / r_b^2 = 0.525477 kg, w = sqrt(2.4e8 / m) = 21371.4 rad/s: separation at pi / w
    r = rattle.impact_response(np.array([0.0]), inertia_wheel=1.16e-3, base_radius_wheel=RB, stiffness=2.4e8,
                               damping=0.0, impact_speed=0.1)
    assert r["mass"] == pytest.approx(1.16e-3 / RB**2, rel=1e-12)
    assert r["separation_time"] == pytest.approx(math.pi / 21371.37, rel=1e-6)
    end = rattle.impact_response(np.array([r["separation_time"]]), inertia_wheel=1.16e-3, base_radius_wheel=RB,
                                 stiffness=2.4e8, damping=0.0, impact_speed=0.1)
    assert end["rate"][0] == pytest.approx(-0.1, rel=1e-6)


# ------------------------------------------------------------------ impact statistics

def _sine(amplitude, offset=0.0, n=40_001, t_end=0.1, f=40.0):
    t = np.linspace(0.0, t_end, n)
    return t, offset + amplitude * np.sin(2 * np.pi * f * t)


@pytest.mark.parametrize("amplitude,offset,expected", [
    (30e-6, 0.0, "none"),          # |xi| <= b throughout
    (5e-6, 60e-6, "none"),         # permanent front contact
    (30e-6, 40e-6, "single_sided"),
    (80e-6, 0.0, "double_sided"),
])
def test_classification_of_synthetic_dte(amplitude, offset, expected):
    t, xi = _sine(amplitude, offset)
    assert rattle.impact_statistics(t, xi, np.zeros_like(t), 50e-6).impact_class == expected


def test_contact_events_of_a_sine():
    # xi = 2 b sin(w t): front contact from (pi/6)/w to (5 pi/6)/w
    t, xi = _sine(100e-6, n=200_001, t_end=0.025)
    s = rattle.impact_statistics(t, xi, np.zeros_like(t), 50e-6)
    w = 2 * np.pi * 40.0
    np.testing.assert_allclose(s.contacts["enter"], [np.pi / 6 / w, 7 * np.pi / 6 / w], atol=1e-8)
    np.testing.assert_allclose(s.contacts["exit"], [5 * np.pi / 6 / w, 11 * np.pi / 6 / w], atol=1e-8)
    np.testing.assert_array_equal(s.contacts["flank"], [1, -1])


def test_first_impact_rms_of_a_synthetic_record():
    # accel = sin(w t) with xi = 2b sin(w t): over the front contact (pi/6..5pi/6)/w the mean
    # of sin^2 is 1/2 + (sin(pi/3) / 2) / (2 pi / 3) = 0.5 + 0.206748 = 0.706748
    t, xi = _sine(100e-6, n=400_001, t_end=0.025)
    s = rattle.impact_statistics(t, xi, np.sin(2 * np.pi * 40.0 * t), 50e-6)
    assert s.impacts_front == 1 and s.impacts_back == 1
    assert s.rms_first_impact == pytest.approx(math.sqrt(0.706748), rel=1e-5)


def test_statistics_errors_are_typed():
    with pytest.raises(WrongLengthError):
        rattle.impact_statistics(np.arange(3.0), np.zeros(2), np.zeros(3), 50e-6)
    with pytest.raises(InvalidParameterError):
        rattle.impact_statistics(np.arange(3.0), np.zeros(3), np.zeros(3), -50e-6)


# ------------------------------------------------------------------ CLI

def test_cli_writes_the_analytic_figures(tmp_path):
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    rattle.add_rattle_command(sub)
    args = parser.parse_args(["rattle", "--study", "all", "--out", str(tmp_path), "--analytic-only"])
    assert args.func(args) == 0
    assert (tmp_path / "fig4_8.png").stat().st_size > 1000
    assert (tmp_path / "fig4_9.png").stat().st_size > 1000


# ------------------------------------------------------------------ against the simulator

def _simulate(rig, duration, fs, channels):
    return rattle.simulate_rig(rig, duration, fs, channels=channels, rtol=1e-10)


@needs_sim
@pytest.mark.slow
def test_first_impact_matches_the_closed_form():
    """(4.16) generalised: two free gears, constant free relative acceleration during the impact."""
    rig = rattle.rattle_rig_spec()
    a = rattle.analysis(rig)
    b = a["half_backlash"]
    ch = ["gears.mesh.dte", "gears.pinion.speed", "gears.wheel.speed", "gears.pinion.accel", "gears.wheel.accel"]
    out = _simulate(rig, 0.3, 4e6, ch)
    t, xi = out["t"], out["gears.mesh.dte"]
    s = rattle.impact_statistics(t, xi, out["gears.wheel.accel"], b, t_start=0.2)
    closed = np.flatnonzero(s.contacts["entered"] & s.contacts["closed"] & (s.contacts["enter"] >= 0.2))
    k = closed[0]
    t0, t1, flank = s.contacts["enter"][k], s.contacts["exit"][k], s.contacts["flank"][k]
    # entry state from the record: v_d = flank (r_b w_p - r_b w_w), a0 = flank (r_b a_p - r_b a_w)
    v_d = flank * RB * (np.interp(t0, t, out["gears.pinion.speed"]) - np.interp(t0, t, out["gears.wheel.speed"]))
    i0 = np.searchsorted(t, t0) - 1
    a0 = flank * RB * (out["gears.pinion.accel"][i0] - out["gears.wheel.accel"][i0])
    inside = (t > t0) & (t < t1)
    ref = rattle.impact_response(t[inside] - t0, inertia_wheel=1.16e-3, base_radius_wheel=RB, stiffness=2.4e8,
                                 damping=a["mesh_damping"], impact_speed=v_d, free_acceleration=a0,
                                 inertia_pinion=7e-3, base_radius_pinion=RB)
    penetration = flank * xi[inside] - b
    peak = np.max(np.abs(ref["penetration"]))
    # identical while the contact force is compressive, whatever the simulator does at release
    both = (t[inside] - t0) < ref["separation_time"]
    assert np.max(np.abs(penetration[both] - ref["penetration"][both])) < 0.01 * peak
    # release: unilateral (force = 0) or dead zone with tension (penetration = 0)
    assert min(abs(t1 - t0 - ref["separation_time"]), abs(t1 - t0 - ref["exit_time"])) < 0.005 * (t1 - t0)


@needs_sim
@pytest.mark.slow
def test_no_rattle_below_and_rattle_above_the_critical_deceleration():
    rig = rattle.rattle_rig_spec(clutch_damping_ratio=0.3)  # short clutch transient
    a = rattle.analysis(rig)
    per_rad = a["pinion_deceleration"] / rig["components"][0]["fluctuation"]  # rad/s^2 per rad/s of dw
    for ratio, expected in [(0.5, "none"), (3.0, {"single_sided", "double_sided"})]:
        spec = rattle.rattle_rig_spec(clutch_damping_ratio=0.3, fluctuation=ratio * a["critical_deceleration"] / per_rad)
        assert rattle.analysis(spec)["rattle"] == (ratio > 1)
        out = _simulate(spec, 1.5, 100e3, ["gears.mesh.dte", "gears.wheel.accel"])
        s = rattle.impact_statistics(out["t"], out["gears.mesh.dte"], out["gears.wheel.accel"], a["half_backlash"],
                                     t_start=1.0)
        if ratio < 1:
            assert s.impact_class == "none"
            assert np.all(out["gears.mesh.dte"][out["t"] >= 1.0] > a["half_backlash"])  # driving flank held
        else:
            assert s.impact_class in expected


@needs_sim
@pytest.mark.slow
def test_undamped_impact_conserves_relative_speed():
    rig = rattle.rattle_rig_spec(zeta=0.0, bearing_drag=False, churning_drag=False)
    b = rattle.analysis(rig)["half_backlash"]
    ch = ["gears.mesh.dte", "gears.pinion.speed", "gears.wheel.speed", "gears.wheel.accel"]
    out = _simulate(rig, 0.2, 4e6, ch)
    t = out["t"]
    s = rattle.impact_statistics(t, out["gears.mesh.dte"], out["gears.wheel.accel"], b, t_start=0.1)
    k = np.flatnonzero(s.contacts["entered"] & s.contacts["closed"] & (s.contacts["enter"] >= 0.1))[0]
    rel = lambda tt: RB * (np.interp(tt, t, out["gears.pinion.speed"]) - np.interp(tt, t, out["gears.wheel.speed"]))  # noqa: E731
    v_in, v_out = rel(s.contacts["enter"][k]), rel(s.contacts["exit"][k])
    # elastic contact, external torques nearly constant over 0.15 ms: restitution 1
    assert v_out == pytest.approx(-v_in, rel=0.01)


@needs_sim
@pytest.mark.slow
def test_reference_run_is_double_sided():
    rig = rattle.rattle_rig_spec()
    a = rattle.analysis(rig)
    out = _simulate(rig, 1.0, 200e3, ["gears.mesh.dte", "gears.wheel.accel"])
    s = rattle.impact_statistics(out["t"], out["gears.mesh.dte"], out["gears.wheel.accel"], a["half_backlash"],
                                 t_start=0.5)
    assert s.impact_class == "double_sided"  # thesis §4.4.2, Fig 4.7
