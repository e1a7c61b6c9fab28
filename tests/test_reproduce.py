"""Realism options and the thesis reproduction: each check against an independent value."""

import argparse

import numpy as np
import pytest

import empt
import empt.detect as det
from empt import realism, reproduce
from empt.cli.reproduce import add_reproduce_command

FS = 50_000.0


def _balanced(n=200_000, amp=5.0, f_e=20.0):
    """A balanced three-phase set of amplitude ``amp`` and its mechanical angle (2 pole pairs)."""
    t = np.arange(n) / FS
    theta_m = 2 * np.pi * (f_e / 2) * t
    th = 2 * theta_m
    cur = np.column_stack([amp * np.cos(th - k * 2 * np.pi / 3) for k in range(3)])
    return {"generator.i_abc": cur, "generator.theta": theta_m}, t


# ----------------------------------------------------------------- measurement


@pytest.mark.parametrize("snr_db", [20.0, 40.0, 60.0])
def test_measured_snr_matches_request(snr_db):
    rec, _ = _balanced()
    cur, _ = realism.measure(rec, snr_db=snr_db, adc_bits=None, encoder_ppr=None,
                             machine_harmonics=None, seed=3)
    clean = rec["generator.i_abc"]
    noise = cur - clean
    snr = 10 * np.log10(np.mean(clean**2, axis=0) / np.mean(noise**2, axis=0))
    # noise-power estimate from n samples has relative std sqrt(2/n) = 0.32 % -> 0.014 dB
    np.testing.assert_allclose(snr, snr_db, atol=0.1)
    # white: the noise of different phases is uncorrelated (|rho| ~ 1/sqrt(n) = 0.002)
    rho = np.corrcoef(noise.T)[0, 1]
    assert abs(rho) < 0.02


def test_adc_error_is_uniform_quantisation():
    rec, _ = _balanced()
    bits, fsc = 12, 10.0
    cur, _ = realism.measure(rec, snr_db=None, adc_bits=bits, full_scale=fsc, encoder_ppr=None,
                             machine_harmonics=None)
    q = 2 * fsc / 2**bits
    err = cur - rec["generator.i_abc"]
    assert np.max(np.abs(err)) <= q / 2 * (1 + 1e-9)
    # uniform on [-q/2, q/2]: rms q / sqrt(12)
    np.testing.assert_allclose(np.sqrt(np.mean(err**2)), q / np.sqrt(12), rtol=0.03)


def test_encoder_quantisation_5000_ppr():
    rec, _ = _balanced()
    _, ang = realism.measure(rec, snr_db=None, adc_bits=None, machine_harmonics=None)
    step = 2 * np.pi / 5000
    err = rec["generator.theta"] - ang
    assert err.min() >= -1e-9 and err.max() < step * (1 + 1e-9)
    counts = ang / step
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)


def test_machine_harmonics_amplitudes_in_dq_spectrum():
    amp = 5.0
    rec, _ = _balanced(n=100_000, amp=amp)  # 2 s: 0.5 Hz bins, f_e = 20 Hz on a bin
    rel = {2: 1e-2, 12: 4e-3, 21: 2e-3}
    cur, _ = realism.measure(rec, snr_db=None, adc_bits=None, encoder_ppr=None,
                             machine_harmonics=rel, seed=5)
    dq = det.abc_to_dq(cur, 2 * rec["generator.theta"])
    f, a_d = det.amplitude_spectrum(dq[:, 0], FS)
    _, a_q = det.amplitude_spectrum(dq[:, 1], FS)
    for h, r in rel.items():
        k = int(np.argmin(np.abs(f - h * 20.0)))
        np.testing.assert_allclose(np.hypot(a_d[k], a_q[k]), r * amp, rtol=1e-3)


# ----------------------------------------------------------------- manufacturing errors


def test_manufacturing_errors_terms_and_copy():
    base = empt.testbed("I")
    m1 = realism.manufacturing_errors(base, sun_eccentricity=4e-6, carrier_eccentricity=0,
                                      pitch_error=0, planet_runout=0, seed=1)
    m2 = realism.manufacturing_errors(base, sun_eccentricity=8e-6, carrier_eccentricity=0,
                                      pitch_error=0, planet_runout=0, seed=1)
    assert "transmission_error" not in base["stage2"]["sun_mesh"]   # input untouched
    t1, t2 = m1["stage2"]["sun_mesh"]["transmission_error"], m2["stage2"]["sun_mesh"]["transmission_error"]
    assert len(t1) == 1 and t1[0]["harmonic"] == pytest.approx(1 / 28)
    assert t2[0]["amplitude"] == 2 * t1[0]["amplitude"] and t2[0]["phase"] == t1[0]["phase"]
    assert m1["stage2"]["ring_mesh"]["transmission_error"] == []
    m1.summary()  # the core accepts the description


def _sideband(model, offset_order, n_revs=12, duration=1.8):
    """0-pk i_q amplitude at mesh order 21 +- offset (orders of the generator shaft)."""
    res = empt.simulate(model, duration, FS, channels=["generator.i_abc", "generator.theta"])
    part = res.window(0.5)
    op = model.operating_point
    r = det.resonance_residual(part["generator.i_abc"], part["generator.theta"], res.fs,
                               mesh_frequency_hz=op["stage2.mesh_frequency_hz"], n_revs=n_revs)
    orders, amp = r.orders, r.spectrum[1]
    out = []
    for o in (21 - offset_order, 21 + offset_order):
        k = int(np.argmin(np.abs(orders - o)))
        assert abs(orders[k] - o) < 1e-9       # on a bin: n_revs is a multiple of 4
        out.append(amp[k])
    return np.array(out)


@pytest.mark.slow
def test_sun_eccentricity_sideband_linear():
    # sun eccentricity relative to the carrier: f_s - f_c = f_GM / N_s, i.e. 21/28 = 0.75 order
    kw = dict(carrier_eccentricity=0, pitch_error=0, planet_runout=0, seed=7)
    ideal = _sideband(empt.testbed("I"), 0.75)
    a1 = _sideband(realism.manufacturing_errors(empt.testbed("I"), sun_eccentricity=3e-6, **kw), 0.75)
    a2 = _sideband(realism.manufacturing_errors(empt.testbed("I"), sun_eccentricity=6e-6, **kw), 0.75)
    assert np.all(a1 > 30 * ideal)                 # the line is the eccentricity's
    np.testing.assert_allclose(a2 / a1, 2.0, rtol=0.02)   # linear in the eccentricity


@pytest.mark.slow
def test_carrier_eccentricity_sideband_linear():
    # carrier eccentricity on the ring meshes: f_c = f_s / 4, i.e. 0.25 order of the sun shaft
    kw = dict(sun_eccentricity=0, pitch_error=0, planet_runout=0, seed=7)
    ideal = _sideband(empt.testbed("I"), 0.25)
    a1 = _sideband(realism.manufacturing_errors(empt.testbed("I"), carrier_eccentricity=3e-6, **kw), 0.25)
    a2 = _sideband(realism.manufacturing_errors(empt.testbed("I"), carrier_eccentricity=9e-6, **kw), 0.25)
    assert np.all(a1 > 30 * ideal)
    np.testing.assert_allclose(a2 / a1, 3.0, rtol=0.02)


# ----------------------------------------------------------------- reproduction


@pytest.mark.slow
def test_healthy_fi_step_converged():
    # the realistic healthy gearbox (manufacturing errors, no measurement noise): the floor the
    # cracked FI is compared to must not be a numerical artefact. 20 vs 10 us agree within 2 %.
    model = realism.manufacturing_errors(empt.testbed("I"), seed=2014)
    op = model.operating_point
    fis = []
    for dt in (20e-6, 10e-6):
        res = empt.simulate(model, 2.0, FS, dt=dt, method="galpha", channels=reproduce.CHANNELS)
        part = res.window(0.5)
        fis.append(reproduce.indicators(part["generator.i_abc"], part["generator.theta"],
                                        res.fs, op, machine_harmonics=()).fi)
    np.testing.assert_allclose(fis[0], fis[1], rtol=0.02)


def test_crack_is_the_thesis_fault():
    f = reproduce.crack().to_spec()
    assert f["gear"] == "annulus" and f["stiffness_drop"] == 2e7
    op = empt.testbed("I", fault=reproduce.crack()).operating_point
    # Table 5.4: f_GM 210 Hz, f_GF 10 Hz at condition I
    assert op["stage2.mesh_frequency_hz"] == pytest.approx(210.0)
    assert op["stage2.fault_frequency_hz"] == pytest.approx(10.0)


def test_cli_parser():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    add_reproduce_command(sub)
    args = parser.parse_args(["reproduce", "--quick", "--out", "x"])
    assert args.quick and args.out == "x" and callable(args.func)


@pytest.mark.slow
def test_quick_reproduction_writes_tables(tmp_path):
    cfg = reproduce.ReproConfig.quick_config()
    cfg.figures = False
    numbers = reproduce.reproduce(tmp_path, config=cfg, log=lambda s: None)
    text = (tmp_path / "tables.md").read_text()
    assert "Table 5.5" in text and "Step study" in text
    h, f = numbers["condition_I"]["healthy"], numbers["condition_I"]["faulty"]
    assert f[0] > h[0] > 0          # the crack raises the proposed FI
    # the two-mass f_N equals (5.9) from the reported J_eq, J_L, k
    m = empt.modes(empt.testbed("I")).two_mass
    assert numbers["modes"]["f_n_hz"] == pytest.approx(
        np.sqrt(m["k"] * (1 / m["j_eq"] + 1 / m["j_l"])) / (2 * np.pi), rel=1e-9)


def test_shipped_realistic_scenario_is_the_default_errors():
    from importlib import resources
    from empt.scenario import load_scenario
    path = resources.files("empt").joinpath("data", "testbed-realistic.toml")
    shipped = load_scenario(str(path))
    ref = realism.manufacturing_errors(empt.testbed("I"), seed=2014)
    for st in ("stage1", "stage2"):
        for mesh in ("sun_mesh", "ring_mesh"):
            assert shipped[st][mesh]["transmission_error"] == ref[st][mesh]["transmission_error"]
