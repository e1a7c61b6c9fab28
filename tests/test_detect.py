"""Resonance-residual pipeline: every assert against an independent value (closed forms, a plain
numpy/scipy implementation written here, Table 5.4, published bearing factors)."""
from __future__ import annotations

import argparse

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

import empt.detect as det
from empt import errors
from empt.frequencies import (
    bearing_frequencies,
    planetary_fault_frequencies,
    planetary_mesh_frequency,
    spur_mesh_frequency,
)

TAU = 2 * np.pi


def park_inverse(d, q, th):
    """i_x = i_d cos(th_x) - i_q sin(th_x), th_b,c = th -+ 2pi/3 (written independently here)."""
    return np.column_stack([d * np.cos(th + s) - q * np.sin(th + s) for s in (0.0, -TAU / 3, TAU / 3)])


def make_record(n_revs=40, fs=40_000.0, drift=0.02, seed=3):
    """Condition-I-like record: 10 rev/s sun, drifting speed, q current with mesh lines at
    orders 21, 42, 63, fault lines around the 446 Hz mode, noise; phases via inverse Park."""
    t_total = n_revs / 10.0 + 0.05
    t = np.arange(int(t_total * fs)) / fs
    theta = TAU * (10.0 * t + drift * 10.0 / (TAU * 0.5) * np.sin(TAU * 0.5 * t))
    rng = np.random.default_rng(seed)
    q = (-3.53 + 0.2 * np.cos(21 * theta) + 0.05 * np.cos(42 * theta + 0.3) + 0.02 * np.cos(63 * theta)
         + 0.003 * np.cos(44 * theta) + 0.002 * np.cos(45 * theta + 1.0) + 0.004 * np.cos(theta)
         + 0.01 * np.cos(12 * 2 * theta) + 2e-4 * rng.standard_normal(t.size))
    d = -3.96 + 0.01 * np.cos(21 * theta)
    return park_inverse(d, q, 2 * theta), theta, fs, d, q


def reference_pipeline(x, theta, fs, p, mesh_order, band, harmonics_orders, n_mesh, w):
    """Plain numpy/scipy version of Fig 5.13 on a given grid density p."""
    n_revs = int(np.floor((theta[-1] - theta[0]) / TAU))
    m = n_revs * p
    grid = theta[0] + np.arange(m) * TAU / p
    t_idx = np.interp(grid, theta, np.arange(theta.size))
    y = make_interp_spline(np.arange(x.size), x, k=7)(t_idx)
    X = np.fft.rfft(y)
    amp = np.abs(X) * 2 / m
    amp[0] /= 2
    t_end = np.interp(theta[0] + n_revs * TAU, theta, np.arange(theta.size)) / fs
    f_nom = n_revs / t_end
    freq = np.arange(X.size) / n_revs * f_nom
    mesh_amp = []
    for i in range(1, n_mesh + 1):
        k = int(round(i * mesh_order * n_revs))
        mesh_amp.append(np.sqrt(np.sum(amp[k - w:k + w + 1] ** 2)))
    Xf = X.copy()
    for o in [i * mesh_order for i in range(1, 200)] + list(harmonics_orders):
        k = int(round(o * n_revs))
        if k < X.size:
            Xf[max(k - w, 0):k + w + 1] = 0
    Xf[(freq < band[0]) | (freq > band[1])] = 0
    r = np.fft.irfft(Xf, m)
    # docs/detection.md: a mesh harmonic whose +-w window holds a machine harmonic's bin is left
    # out of the sum of (5.18)
    machine_bins = [int(round(o * n_revs)) for o in harmonics_orders]
    used = [i for i in range(1, n_mesh + 1)
            if not any(abs(int(round(i * mesh_order * n_revs)) - b) <= w for b in machine_bins)]
    return crest_to_trough(Xf, m) / np.sum([mesh_amp[i - 1] for i in used]), np.array(mesh_amp), r, f_nom


def crest_to_trough(spectrum, m, up=16):
    """Peak-to-peak of the band-limited signal of `spectrum` (an rfft of m points) as a function:
    sampled `up` times finer (zero padding), each extreme moved to the vertex of its parabola."""
    r = np.fft.irfft(spectrum, up * m) * up
    out = 0.0
    for sign in (1.0, -1.0):
        i = int(np.argmax(sign * r))
        a, b, c = sign * r[i - 1], sign * r[i], sign * r[(i + 1) % r.size]
        d = 0.5 * (a - c) / (a - 2 * b + c)
        out += b - 0.25 * (a - c) * d
    return out


def test_pipeline_matches_plain_numpy_implementation():
    cur, theta, fs, _, _ = make_record()
    harm = det.TESTBED_MACHINE_HARMONICS
    res = det.resonance_residual(cur, theta, fs, mesh_frequency_hz=210.0, fault_frequency_hz=10.0,
                                 machine_harmonics=harm, samples_per_rev=4096)
    # independent dq of the phases, then the reference pipeline
    th_e = 2 * theta
    q_ref = -(2 / 3) * sum(cur[:, k] * np.sin(th_e + s) for k, s in enumerate((0.0, -TAU / 3, TAU / 3)))
    fi, mesh_amp, r, f_nom = reference_pipeline(q_ref, theta, fs, 4096, 210.0 / res.params["nominal_speed_hz"],
                                                (400, 500), [2 * h for h in harm], 3, 1)
    assert res.params["nominal_speed_hz"] == pytest.approx(f_nom, rel=1e-12)
    # Rust interpolates with 12-point Lagrange, the reference with a degree-7 spline: in-band
    # values differ by the spline's O((2 pi f_hi / fs)^8) error, far inside the cubic bound
    # (2 pi 500 / 40000)^4 = 3.8e-5 kept here
    tol = (TAU * 500 / fs) ** 4
    assert res.fi == pytest.approx(fi, rel=tol)
    np.testing.assert_allclose(res.mesh_amplitudes, mesh_amp, rtol=tol)
    # both interpolators are one-sided at the record's ends, where they differ most: compare
    # the residual away from the first and last 1 % of the grid (the FI above covers it all)
    e = r.size // 100
    np.testing.assert_allclose(res.residual[e:-e], r[e:-e], atol=tol * np.ptp(r))
    assert res.params["samples_per_rev"] == 4096 and res.params["n_revs"] == 40


def test_fi_closed_form_and_existing_indicator():
    # constant 10 rev/s, grid on the samples: residual = b cos(45 th) exactly, PP = 2b
    fs, n_revs = 45_000.0, 12
    theta = TAU * 10.0 * np.arange(n_revs * 4500 + 1) / fs
    q = -3.5 + 0.2 * np.cos(21 * theta) + 0.05 * np.cos(42 * theta) + 0.03 * np.cos(63 * theta) \
        + 0.004 * np.cos(45 * theta) + 0.007 * np.cos(theta + 0.2) + 0.05 * np.cos(30 * theta)
    dq = np.column_stack((np.full_like(q, -3.9), q))
    res = det.resonance_residual(dq, theta, fs, mesh_order=21, fault_order=1, samples_per_rev=4500)
    s = 0.2 + 0.05 + 0.03
    assert res.fi == pytest.approx(0.008 / s, rel=1e-9)
    assert res.fi_existing == pytest.approx(0.007 / s, rel=1e-9)
    np.testing.assert_allclose(res.mesh_amplitudes, [0.2, 0.05, 0.03], rtol=1e-9)
    f, a = res.spectrum
    k = np.argmin(abs(f - 450.0))
    assert f[k] == pytest.approx(450.0) and a[k] == pytest.approx(0.004, rel=1e-9)
    assert res.sidebands.shape == (3, 7)
    t, r = res
    np.testing.assert_allclose(r, 0.004 * np.cos(45 * TAU * 10 * t), atol=1e-10)
    # params reproduce the run
    again = det.resonance_residual(dq, theta, fs, **{k: res.params[k] for k in (
        "mesh_order", "fault_order", "samples_per_rev", "band_hz", "machine_harmonics",
        "n_mesh_harmonics", "zero_width", "component", "pole_pairs", "n_revs", "nominal_speed_hz")})
    assert again.fi == res.fi


def test_runup_line_stays_in_one_bin():
    fs, t_total = 20_000.0, 4.0
    t = np.arange(int(fs * t_total)) / fs
    theta = TAU * (8.0 * t + 0.5 * 1.0 * t ** 2)  # 8 -> 12 rev/s
    x = np.cos(21 * theta)
    ang, y, grid = det.order_resample(x, theta, fs)
    f, a = det.amplitude_spectrum(y, grid["samples_per_rev"])
    k = 21 * grid["n_revs"]
    assert f[k] == pytest.approx(21.0)
    assert a[k] ** 2 / np.sum(a ** 2) > 1 - 1e-8
    assert grid["min_speed_hz"] == pytest.approx(8.0, rel=0.02)


def test_amplitude_spectrum_against_naive_dft():
    rng = np.random.default_rng(5)
    for n in (9, 64, 101):
        x = rng.standard_normal(n)
        f, a = det.amplitude_spectrum(x, 100.0)
        k = np.arange(n // 2 + 1)
        dft = np.array([np.sum(x * np.exp(-2j * np.pi * kk * np.arange(n) / n)) for kk in k])
        want = 2 * np.abs(dft) / n
        want[0] /= 2
        if n % 2 == 0:
            want[-1] /= 2
        np.testing.assert_allclose(a, want, atol=1e-12)
        np.testing.assert_allclose(f, k * 100.0 / n)


def test_park_round_trip_and_convention():
    rng = np.random.default_rng(1)
    th = rng.uniform(-10, 10, 200)
    dq = rng.normal(size=(200, 2))
    abc = det.dq_to_abc(dq, th)
    np.testing.assert_allclose(abc, park_inverse(dq[:, 0], dq[:, 1], th), atol=1e-12)
    np.testing.assert_allclose(det.abc_to_dq(abc, th), dq, atol=1e-12)


def test_band_centred_on_mode_and_components():
    cur, theta, fs, d, q = make_record(n_revs=20)
    a = det.resonance_residual(cur, theta, fs, mesh_order=21, band_center_hz=450.0, band_half_width_hz=50.0)
    b = det.resonance_residual(cur, theta, fs, mesh_order=21, band_hz=(400, 500))
    assert a.fi == pytest.approx(b.fi, rel=1e-12) and a.params["band_hz"] == (400.0, 500.0)
    # the d current carries no in-band line: what is left in its band is the q noise (2e-4 A
    # white, 1e-6 of it per bin in band) seen through the phase interpolation, far below q's lines
    c = det.resonance_residual(cur, theta, fs, mesh_order=21, component="d")
    assert c.peak_to_peak < 1e-5 * b.peak_to_peak
    with pytest.raises(errors.SignalParameterError):
        det.resonance_residual(cur, theta, fs, mesh_order=21, component="x")


def test_pipeline_object_reuse_gives_identical_results():
    cur, theta, fs, _, _ = make_record(n_revs=10)
    pipe = det.ResonanceResidual(fs, mesh_frequency_hz=210.0)
    r1, r2 = pipe(cur, theta), pipe(cur, theta)
    assert r1.fi == r2.fi
    np.testing.assert_array_equal(r1.residual, r2.residual)


def test_the_function_reuses_its_plans_and_gives_the_objects_results():
    """`resonance_residual` keeps the core pipelines of its last two settings: repeated calls,
    calls from threads at once (a pipeline found busy runs that call on a fresh copy) and a
    private `ResonanceResidual` give the same bits."""
    import concurrent.futures

    cur, theta, fs, _, _ = make_record(n_revs=10)
    own = det.ResonanceResidual(fs, mesh_frequency_hz=210.0, fault_frequency_hz=10.0)(cur, theta)
    first = det.resonance_residual(cur, theta, fs, mesh_frequency_hz=210.0, fault_frequency_hz=10.0)
    kept = dict(det._SHARED)
    again = det.resonance_residual(cur, theta, fs, mesh_frequency_hz=210.0, fault_frequency_hz=10.0)
    assert kept and all(det._SHARED.get(k) is v for k, v in kept.items())  # planned once
    with concurrent.futures.ThreadPoolExecutor(4) as ex:
        many = list(ex.map(lambda _: det.resonance_residual(
            cur, theta, fs, mesh_frequency_hz=210.0, fault_frequency_hz=10.0), range(8)))
    for r in [first, again, *many]:
        assert r.fi == own.fi and r.fi_tsa == own.fi_tsa and r.comb_p_value == own.comb_p_value
        np.testing.assert_array_equal(r.residual, own.residual)
    # other settings: at most two kept, the least recently used dropped
    for band in [(390.0, 500.0), (380.0, 500.0), (390.0, 500.0), (370.0, 500.0)]:
        det.resonance_residual(cur, theta, fs, mesh_frequency_hz=210.0, band_hz=band)
    assert len(det._SHARED) <= det._SHARED_MAX == 2
    kept_bands = [dict(k[1])["band_hz"] for k in det._SHARED]
    assert kept_bands == [(390.0, 500.0), (370.0, 500.0)]


def test_the_memory_layout_of_the_current_does_not_change_the_result():
    """C-ordered (n, 3) rows are read in one block, other layouts by columns: the same bits;
    the spectrum's axes (computed on first use) are k / n_revs and their Hz at the nominal
    speed."""
    cur, theta, fs, _, _ = make_record(n_revs=12)
    pipe = det.ResonanceResidual(fs, mesh_frequency_hz=210.0, fault_frequency_hz=10.0)
    raw = pipe._pipe_for(theta)  # the binding: the wrapper makes every array C-ordered
    rows, cols = raw.run(np.ascontiguousarray(cur), theta), raw.run(np.asfortranarray(cur), theta)
    assert rows["fi"] == cols["fi"] and rows["fi_tsa"] == cols["fi_tsa"]
    np.testing.assert_array_equal(rows["residual"], cols["residual"])
    dq = det.abc_to_dq(cur, 2 * theta)
    np.testing.assert_array_equal(raw.run(dq, theta)["residual"], raw.run(np.asfortranarray(dq), theta)["residual"])
    rows = pipe(cur, theta)
    p = rows.params
    np.testing.assert_array_equal(rows.orders, np.arange(rows.orders.size) / p["n_revs"])
    f, a = rows.spectrum
    assert a.size == rows.orders.size == p["n_resampled"] // 2 + 1
    np.testing.assert_allclose(f, rows.orders * p["nominal_speed_hz"], rtol=0, atol=0)
    fb, ab = rows.filtered_spectrum
    lo, hi = p["band_bins"]
    assert np.all(ab[:lo] == 0) and np.all(ab[hi + 1:] == 0) and np.all(ab[lo:hi + 1] <= a[lo:hi + 1])


def test_typed_errors():
    cur, theta, fs, _, _ = make_record(n_revs=5)
    with pytest.raises(errors.SignalParameterError) as e:
        det.resonance_residual(cur, theta, fs)
    assert e.value.field == "mesh_frequency_hz"
    with pytest.raises(errors.WrongLengthError) as e:
        det.resonance_residual(cur[:-3], theta, fs, mesh_order=21)
    assert e.value.expected == theta.size and e.value.found == theta.size - 3
    with pytest.raises(errors.WrongLengthError):
        det.resonance_residual(cur[:, 0], theta, fs, mesh_order=21)
    with pytest.raises(errors.WrongLengthError):
        det.resonance_residual(np.zeros((theta.size, 4)), theta, fs, mesh_order=21)
    bad = cur.copy()
    bad[10, 1] = np.nan
    with pytest.raises(errors.NonFiniteError) as e:
        det.resonance_residual(bad, theta, fs, mesh_order=21)
    assert e.value.index == 10
    back = theta.copy()
    back[50] = back[48]
    with pytest.raises(errors.NonMonotonicError) as e:
        det.resonance_residual(cur, back, fs, mesh_order=21)
    assert e.value.index == 50 and isinstance(e.value, ValueError)
    with pytest.raises(errors.SignalParameterError) as e:
        det.resonance_residual(cur, theta, fs, mesh_order=21, band_hz=(19_000, 25_000))
    assert e.value.field == "band_hz"
    with pytest.raises(errors.SignalParameterError):
        det.resonance_residual(cur, theta, fs, mesh_order=21, band_hz=(500, 400))


def test_frequencies_testbed_and_bearing():
    # Table 5.4: f_GM 210/525 Hz and f_GF 10/25 Hz at 600/1500 rpm
    assert planetary_mesh_frequency(28, 84, 10.0) == pytest.approx(210.0)
    f = planetary_fault_frequencies(28, 28, 84, 4, 25.0)
    assert f["mesh_hz"] == pytest.approx(525.0) and f["annulus_fault_hz"] == pytest.approx(25.0)
    assert spur_mesh_frequency(25, 10.0) == pytest.approx(250.0)
    # CWRU SKF 6205 published multiples: BPFI 5.4152, BPFO 3.5848, FTF 0.39828, 2 BSF 4.7135
    b = bearing_frequencies(9, 0.3126, 1.537, 0.0, 1.0)
    assert b["bpfi_hz"] == pytest.approx(5.4152, rel=2e-4)
    assert b["bpfo_hz"] == pytest.approx(3.5848, rel=2e-4)
    assert b["ftf_hz"] == pytest.approx(0.39828, rel=2e-4)
    assert 2 * b["bsf_hz"] == pytest.approx(4.7135, rel=2e-4)
    with pytest.raises(errors.SignalParameterError):
        bearing_frequencies(9, 2.0, 1.0)


def test_realism_helpers_seeded():
    x = np.column_stack([np.sin(np.arange(200_000) * 0.01 + s) for s in (0, 2, 4)])
    y1 = det.add_white_noise(x, 30.0, seed=9)
    y2 = det.add_white_noise(x, 30.0, seed=9)
    np.testing.assert_array_equal(y1, y2)
    snr = 10 * np.log10(np.mean(x ** 2, axis=0) / np.mean((y1 - x) ** 2, axis=0))
    np.testing.assert_allclose(snr, 30.0, atol=0.05)
    assert not np.allclose(y1[:, 0] - x[:, 0], y1[:, 1] - x[:, 1])
    q = det.quantize_adc(np.array([[0.13, -0.2], [2.0, -2.0]]), bits=4, full_scale=1.0)  # step 1/8
    np.testing.assert_allclose(q, [[0.125, -0.25], [0.875, -1.0]])
    enc = det.quantize_encoder(np.array([0.0, 0.99, 1.01]) * TAU / 4, ppr=4)
    np.testing.assert_allclose(enc, [0.0, 0.0, TAU / 4])
    # a dq-frame harmonic h = 12 reads at 12 f_e in i_q: the pipeline zeroes it
    cur, theta, fs, _, _ = make_record(n_revs=10)
    th_e = 2 * theta
    with_h = det.inject_machine_harmonics(cur, th_e, [12.0], [0.05])
    dq = det.abc_to_dq(with_h - cur, th_e)
    ang, y, grid = det.order_resample(dq[:, 1], theta, fs)
    f, a = det.amplitude_spectrum(y, grid["samples_per_rev"])
    assert a[24 * grid["n_revs"]] == pytest.approx(0.05, rel=1e-4)


def test_encoder_quantised_angle_is_accepted():
    cur, theta, fs, _, _ = make_record(n_revs=20, drift=0.0)
    exact = det.resonance_residual(cur, theta, fs, mesh_order=21, fault_order=1)
    enc = det.quantize_encoder(theta, ppr=4096)
    coarse = det.resonance_residual(cur, enc, fs, mesh_order=21, fault_order=1)
    assert coarse.fi == pytest.approx(exact.fi, rel=0.02)


def test_plot_and_cli(tmp_path, capsys):
    from matplotlib.figure import Figure

    cur, theta, fs, _, _ = make_record(n_revs=10)
    res = det.resonance_residual(cur, theta, fs, mesh_frequency_hz=210.0, fault_frequency_hz=10.0)
    fig = res.plot(fig=Figure())
    assert len(fig.axes) == 3
    path = tmp_path / "rec.npz"
    np.savez(path, ia=cur[:, 0], ib=cur[:, 1], ic=cur[:, 2], angle=theta)
    parser = argparse.ArgumentParser(prog="empt")
    sub = parser.add_subparsers(dest="command")
    from empt.cli.detect import add_detect_command

    add_detect_command(sub)
    args = parser.parse_args(["detect", str(path), "--fs", str(fs), "--band", "400", "500",
                              "--mesh-frequency", "210", "--fault-frequency", "10", "--out", str(tmp_path / "fig")])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert f"{res.fi:.6g}" in out and f"{res.fi_existing:.6g}" in out
    assert (tmp_path / "fig" / "rec_residual.png").stat().st_size > 1000


def test_encoder_staircase_is_detected_and_smoothed():
    # 5000 counts/rev at 10 rev/s and 40 kHz: 1.25 counts per sample; the staircase's resolution
    # is found from its steps, and the indicators do not depend on the counts' phase offset
    cur, theta, fs, _, _ = make_record(n_revs=20)
    q = TAU / 5000
    fis = []
    for offset in (0.0, 0.5):
        enc = np.floor(theta / q + offset) * q
        assert det.encoder_resolution(enc) == 5000
        fis.append(det.resonance_residual(cur, enc, fs, mesh_order=21, period_revs=1).fi)
    exact = det.resonance_residual(cur, theta, fs, mesh_order=21, period_revs=1).fi
    assert fis[1] == pytest.approx(fis[0], rel=0.01)
    assert fis[0] == pytest.approx(exact, rel=0.02)
    # a smooth angle is not a staircase
    assert det.encoder_resolution(theta) is None


def test_a_start_up_trend_is_reported_and_a_settled_record_is_not():
    # i_q with mesh and fault-order content; one record adds a decaying start-up offset of
    # 0.05 A (time constant 0.2 s), far above the 1e-3 of the mesh amplitudes that the test needs
    fs, f_shaft = 20_000.0, 10.0
    t = np.arange(int(4.0 * fs)) / fs
    theta = 2 * np.pi * f_shaft * t
    q = -3.5 + 0.2 * np.cos(21 * theta) + 1e-3 * np.cos(theta / 4)
    q = q + 1e-4 * np.random.default_rng(3).standard_normal(t.size)
    d = np.full_like(q, -0.1)
    kw = dict(mesh_order=21.0, fault_order=0.75, period_revs=4.0)
    settled = det.resonance_residual(np.column_stack([d, q]), theta, fs, **kw)
    assert not any("start-up" in w for w in settled.warnings), settled.warnings
    drift = q + 0.05 * np.exp(-t / 0.2)
    trend = det.resonance_residual(np.column_stack([d, drift]), theta, fs, **kw)
    assert any("start-up trend" in w for w in trend.warnings), trend.warnings
    # the period means are the record's own: the 4-revolution periods that the angle's span
    # holds whole (the last, one sample short of 40 revolutions, is left out)
    per = 4 * fs / f_shaft
    n_whole = int((theta[-1] - theta[0]) // (4 * TAU))
    assert n_whole == 9
    expect = drift[: int(n_whole * per)].reshape(n_whole, -1).mean(axis=1)
    assert trend.period_means.size == n_whole
    np.testing.assert_allclose(trend.period_means, expect, rtol=0, atol=1e-12)
    # dropping the transient (start=) removes the warning
    later = det.resonance_residual(np.column_stack([d, drift]), theta, fs, start=1.6, **kw)
    assert not any("start-up" in w for w in later.warnings), later.warnings


@pytest.fixture(scope="module")
def testbed_records():
    """Healthy and cracked testbed, 4 s at 20 kHz (40 generator, 10 carrier revolutions)."""
    import empt
    out = {}
    for name, fault in (("healthy", None), ("cracked", empt.ToothFault())):
        m = empt.testbed(fault=fault)
        r = empt.simulate(m, 4.0, 20_000.0, channels=["generator.i_abc", "generator.theta"], rtol=1e-6)
        op = m.summary()["operating_point"]
        kw = dict(mesh_frequency_hz=op["stage2.mesh_frequency_hz"],
                  fault_frequency_hz=op["stage2.fault_frequency_hz"],
                  machine_harmonics=det.TESTBED_MACHINE_HARMONICS, period_revs=4.0)
        out[name] = (r["generator.i_abc"], r["generator.theta"], kw)
    return out


def test_the_indicators_do_not_depend_on_samples_per_rev(testbed_records):
    # Issue 13 item 2: within 1 % under any allowed grid. Reference: the default grid (p = 2048
    # at 20 kHz and 10 rev/s). The coarse grids low-pass the record first and hold as few as 5
    # samples per period of the band's top (FI from the samples alone moved by 7.8 % at 256);
    # 384 and 4096 interpolate onto other points than the default. The crack's indicators move
    # by 1e-6 or less on every grid. The healthy record's FI is the integration's floor
    # (residual lines of 1e-13 A, 2e-7 to 4e-6 of the mesh lines depending on the grid): it
    # stays a floor, far below the crack's.
    fs = 20_000.0
    cur, theta, kw = testbed_records["cracked"]
    ref = det.resonance_residual(cur, theta, fs, **kw)
    assert ref.params["samples_per_rev"] == 2048
    for p in (256, 384, 512, 1024, 4096):
        r = det.resonance_residual(cur, theta, fs, samples_per_rev=p, **kw)
        for key in ("fi", "fi_tsa", "fi_existing"):
            assert getattr(r, key) == pytest.approx(getattr(ref, key), rel=0.01), (p, key)
        cur_h, theta_h, _ = testbed_records["healthy"]
        assert det.resonance_residual(cur_h, theta_h, fs, samples_per_rev=p, **kw).fi < 1e-3 * ref.fi


def test_encoder_counts_under_a_speed_swing_give_the_exact_angles_indicator_at_any_phase():
    # A slow speed swing moves the count rate past simple fractions of the sample rate (1.25
    # counts per sample at 5000 counts, 0.256 at 1024), where the counts leave the sub-count
    # phase of the angle open. Reference: FI of the same record with the exact angle.
    # (With lines on the chord alone, the swings below gave up to 1.057 and 1.52 of it.)
    for counts, swings in ((5000, (0.002, 0.01, 0.012, 0.03)), (1024, (0.02, 0.035))):
        q = TAU / counts
        for swing in swings:
            cur, theta, fs, _, _ = make_record(n_revs=20, drift=swing)
            exact = det.resonance_residual(cur, theta, fs, mesh_order=21, period_revs=1).fi
            ratios = [det.resonance_residual(cur, np.floor(theta / q + off) * q, fs, mesh_order=21,
                                             period_revs=1).fi / exact for off in (0.0, 0.3, 0.7)]
            assert np.all(np.abs(np.array(ratios) - 1.0) < 0.01), (counts, swing, ratios)
    # one count per sample (5000 counts at 50 kHz), where a swing passes the count rate through
    # 1 twice: measured up to 1.0037 (1.019 with an unweighted trend, up to 1.40 with lines on
    # the chord alone)
    q = TAU / 5000
    for swing in (0.005, 0.01):
        cur, theta, fs, _, _ = make_record(n_revs=20, drift=swing, fs=50_000.0)
        exact = det.resonance_residual(cur, theta, fs, mesh_order=21, period_revs=1).fi
        ratios = [det.resonance_residual(cur, np.floor(theta / q + off) * q, fs, mesh_order=21,
                                         period_revs=1).fi / exact for off in (0.1, 0.45, 0.8)]
        assert np.all(np.abs(np.array(ratios) - 1.0) < 0.01), (swing, ratios)


def test_encoder_counts_give_the_indicator_of_the_exact_angle_at_any_resolution_and_phase(testbed_records):
    # The encoder as the model reads it (floor of the angle in counts), at resolutions whose
    # counts per sample (2.5 at 5000 counts and 10 rev/s) are a simple fraction or drift slowly
    # past one (4999, 5001, 5003), one coarser than a count per sample (1024), each at three
    # phase offsets of the count boundaries. Reference: FI of the same record with the exact
    # angle. (Before the smoothing window adapted, 5001 counts gave FI 5.8 against 0.038.)
    fs = 20_000.0
    fi = {}
    for name, (cur, theta, kw) in testbed_records.items():
        exact = det.resonance_residual(cur, theta, fs, **kw)
        for ppr in (1024, 4999, 5000, 5001, 5003):
            d = TAU / ppr
            for off in (0.0, 0.25, 0.5):
                enc = np.floor(theta / d + off) * d
                assert det.encoder_resolution(enc) == ppr
                r = det.resonance_residual(cur, enc, fs, **kw)
                fi[name, ppr, off] = (r.fi / exact.fi, r.fi_tsa / exact.fi_tsa)
    cracked = np.array([v for k, v in fi.items() if k[0] == "cracked"])
    healthy = np.array([v for k, v in fi.items() if k[0] == "healthy"])
    # the crack's indicator is the exact angle's within 1 % (measured 0.995 at every setting)
    assert np.all(np.abs(cracked - 1.0) < 0.01), cracked
    # the healthy floor (2.2e-7 with the exact angle) rises to about 1.3e-6 with any encoder,
    # the same at every resolution and phase (measured spread 2 %), still 3e4 below the crack
    assert healthy[:, 0].max() / healthy[:, 0].min() < 1.05, healthy
    assert healthy[:, 1].max() / healthy[:, 1].min() < 1.05, healthy


def test_band_residual_is_the_inverse_of_the_band_and_refuses_what_does_not_fit():
    # Closed form: bins X_1 = 0.5, X_3 = 0.25j of a grid of 16 give cos(2 pi k/16) - 0.5 sin(6 pi k/16)
    from empt import _empt

    k = np.arange(16)
    r = _empt.band_residual(np.array([0.5, 0, 0.25j]), 1, 16)
    np.testing.assert_allclose(r, np.cos(TAU * k / 16) - 0.5 * np.sin(3 * TAU * k / 16), atol=1e-15)
    with pytest.raises(ValueError, match="band"):
        _empt.band_residual(np.ones(3, complex), 7, 16)  # bins 7..9 beyond the Nyquist bin 8
    with pytest.raises(MemoryError):
        _empt.band_residual(np.ones(3, complex), 0, 1 << 60)


def test_the_residual_made_on_first_access_is_the_inverse_of_the_band_spectrum():
    # Second method: numpy's irfft of the result's band bins placed on the grid's half spectrum
    cur, theta, fs, _, _ = make_record(n_revs=20)
    r = det.resonance_residual(cur, theta, fs, mesh_order=21, period_revs=1)
    m = r.params["n_revs"] * r.params["samples_per_rev"]
    lo, hi = r.params["band_bins"]
    spec = np.zeros(m // 2 + 1, complex)
    spec[lo:hi + 1] = r.band_spectrum * m  # band_spectrum carries the inverse's 1/m
    np.testing.assert_allclose(r.residual, np.fft.irfft(spec, n=m), atol=1e-12 * np.abs(r.residual).max())
    assert r.residual.size == m
