"""empt.io.read_measurement: formats, column mapping and typed errors."""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from scipy.io import savemat

from empt import errors
from empt.io import read_measurement

TAU = 2 * np.pi
FS = 5000.0


def record(n=5000):
    t = np.arange(n) / FS
    theta = TAU * 10 * t
    cols = {"ia": np.cos(2 * theta), "ib": np.cos(2 * theta - TAU / 3), "ic": np.cos(2 * theta + TAU / 3)}
    return t, theta, cols


def write_csv(path, names, arrays):
    np.savetxt(path, np.column_stack(arrays), delimiter=",", header=",".join(names), comments="")


def test_csv_with_mapping_and_fs_from_time(tmp_path):
    t, theta, c = record()
    p = tmp_path / "m.csv"
    write_csv(p, ["time_s", "I1", "I2", "I3", "enc_deg"], [t, c["ia"], c["ib"], c["ic"], np.degrees(theta) % 360])
    m = read_measurement(p, columns={"time": "time_s", "ia": "I1", "ib": "I2", "ic": "I3", "angle": "enc_deg"},
                         angle_unit="deg")
    assert m.fs == pytest.approx(FS, rel=1e-9)
    assert m.current.shape == (t.size, 3) and m.frame == "abc"
    # the wrapped encoder angle is unwrapped back to the continuous angle
    np.testing.assert_allclose(m.angle, theta, atol=1e-9)
    np.testing.assert_allclose(m.current[:, 1], c["ib"], atol=1e-12)


def test_npz_and_mat_default_names(tmp_path):
    t, theta, c = record()
    np.savez(tmp_path / "m.npz", angle=theta, **c)
    m = read_measurement(tmp_path / "m.npz", fs=FS)
    np.testing.assert_array_equal(m.angle, theta)
    np.testing.assert_allclose(m.time, t)
    savemat(tmp_path / "m.mat", {"angle": theta, "id": np.ones_like(t), "iq": 2 * np.ones_like(t)})
    m = read_measurement(tmp_path / "m.mat", fs=FS)
    assert m.frame == "dq" and m.current.shape == (t.size, 2)
    assert m.current[0, 1] == 2.0


def test_tacho_column(tmp_path):
    t, theta, c = record(20_000)
    tacho = (np.mod(theta, TAU) < np.pi).astype(float)
    np.savez(tmp_path / "m.npz", tacho=tacho, **c)
    m = read_measurement(tmp_path / "m.npz", fs=FS)
    # one pulse per rev, first rising edge at theta = 2 pi; a sampled edge is known to a sample
    np.testing.assert_allclose(m.angle[1000:-1000], theta[1000:-1000] - TAU, atol=TAU * 10 / FS)


def test_typed_errors(tmp_path):
    t, theta, c = record()
    np.savez(tmp_path / "nocol.npz", angle=theta, ia=c["ia"], ib=c["ib"])
    with pytest.raises(errors.DataError) as e:
        read_measurement(tmp_path / "nocol.npz", fs=FS)
    assert e.value.field == "ic"
    np.savez(tmp_path / "len.npz", angle=theta[:-1], **c)
    with pytest.raises(errors.WrongLengthError) as e:
        read_measurement(tmp_path / "len.npz", fs=FS)
    assert (e.value.expected, e.value.found) == (t.size, t.size - 1)
    bad = dict(c)
    bad["ib"] = c["ib"].copy()
    bad["ib"][7] = np.nan
    np.savez(tmp_path / "nan.npz", angle=theta, **bad)
    with pytest.raises(errors.NonFiniteError) as e:
        read_measurement(tmp_path / "nan.npz", fs=FS)
    assert e.value.index == 7 and e.value.field == "ib"
    back = theta.copy()
    back[100:] -= 0.5  # a backward step, too small to be a wrap
    np.savez(tmp_path / "back.npz", angle=back, **c)
    with pytest.raises(errors.NonMonotonicError) as e:
        read_measurement(tmp_path / "back.npz", fs=FS)
    assert e.value.index == 100
    np.savez(tmp_path / "nofs.npz", angle=theta, **c)
    with pytest.raises(errors.DataError):
        read_measurement(tmp_path / "nofs.npz")
    with pytest.raises(errors.DataError):
        read_measurement(tmp_path / "missing.csv", fs=FS)
    (tmp_path / "x.xyz").write_text("1")
    with pytest.raises(errors.DataError):
        read_measurement(tmp_path / "x.xyz", fs=FS)
    with pytest.raises(errors.DataError):
        read_measurement(tmp_path / "nofs.npz", fs=FS, columns={"volts": "ia"})


@pytest.mark.skipif(importlib.util.find_spec("nptdms") is not None, reason="npTDMS installed")
def test_tdms_without_nptdms_is_a_clear_error(tmp_path):
    p = tmp_path / "m.tdms"
    p.write_bytes(b"TDSm")
    with pytest.raises(errors.DataError, match="npTDMS"):
        read_measurement(p)


@pytest.mark.skipif(importlib.util.find_spec("nptdms") is None, reason="npTDMS not installed")
def test_tdms_round_trip(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    t, theta, c = record()
    p = tmp_path / "m.tdms"
    with TdmsWriter(p) as w:
        w.write_segment([ChannelObject("g", k, v, properties={"wf_increment": 1 / FS}) for k, v in
                         dict(angle=theta, **c).items()])
    m = read_measurement(p)
    assert m.fs == pytest.approx(FS)
    np.testing.assert_allclose(m.angle, theta)


def test_reads_a_result_saved_by_empt(tmp_path):
    import empt

    if not hasattr(empt._empt, "simulate"):
        pytest.skip("no simulator in this build")
    res = empt.simulate(empt.testbed("I"), 0.05, 5000.0,
                        channels=["generator.i_abc", "generator.encoder"])
    path = tmp_path / "run.npz"
    res.save(path)
    m = read_measurement(path)
    # the phase currents and the encoder angle come back as saved, fs from the time axis
    np.testing.assert_array_equal(np.column_stack([m.current[:, k] for k in range(3)]),
                                  res["generator.i_abc"])
    assert m.fs == pytest.approx(5000.0)
