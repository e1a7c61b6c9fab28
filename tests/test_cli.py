"""The empt command line."""
import subprocess
import sys
import types

import numpy as np
import pytest

import empt
import empt._empt as core
from empt import cli
from empt.presets import testbed as make_testbed
from empt.results import load_result
from empt.scenario import load_scenario

from test_simulate import FakeCore

HAVE_SIMULATE = hasattr(core, "simulate")


def run(argv, capsys):
    code = cli.main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("argv", [["--help"], ["demo", "--help"], ["simulate", "--help"],
                                  ["modes", "--help"], ["info", "--help"]])
def test_help(argv, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "usage: empt" in out


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for command in ("demo", "simulate", "modes", "info"):
        assert command in out


def test_no_command_prints_help(capsys):
    code, out, _ = run([], capsys)
    assert code == 0 and "usage: empt" in out


def test_python_dash_m(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "empt", "--help"], capture_output=True,
                          text=True, cwd=tmp_path, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "simulate" in proc.stdout


def test_parse_assignment():
    assert cli.parse_assignment("coupling2.stiffness=6e4") == ("coupling2.stiffness", 6e4)
    assert cli.parse_assignment("a.b = [1, 2]") == ("a.b", [1, 2])
    assert cli.parse_assignment('x={kind="constant", rpm=900.0}') == (
        "x", {"kind": "constant", "rpm": 900.0})
    assert cli.parse_assignment("gear=annulus") == ("gear", "annulus")


def test_info_toml_of_preset_with_set(capsys, tmp_path):
    code, out, _ = run(["info", "testbed:III", "--toml", "--set", "coupling2.stiffness=6e4"],
                       capsys)
    assert code == 0
    path = tmp_path / "s.toml"
    path.write_text(out)
    m = load_scenario(path)
    assert m.spec == make_testbed("III", coupling2__stiffness=6e4).spec


def test_errors_become_exit_codes(capsys, tmp_path):
    code, _, err = run(["info", "testbed", "--toml", "--set", "coupling9.stiffness=1"], capsys)
    assert code == 2 and "coupling9" in err
    code, _, err = run(["info", str(tmp_path / "missing.toml")], capsys)
    assert code == 2 and "missing.toml" in err


def test_every_command_group_is_registered():
    # imported normally (empt.cli.GROUPS), not looked up by name at run time
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == {"demo", "simulate", "modes", "info", "detect", "rattle",
                                "sweep", "reproduce", "runup", "fmu"}


@pytest.fixture
def fake(monkeypatch):
    f = FakeCore()
    for name in ("simulate", "modes"):
        monkeypatch.setattr(core, name, getattr(f, name), raising=False)
    monkeypatch.setattr(core, "validate", lambda spec: {
        "dofs": ["motor", "generator"], "ports": {}, "components": [],
        "channels": ["generator.i_q", "generator.i_abc", "generator.speed",
                     "generator.encoder"],
        "operating_point": {"stage2.mesh_frequency_hz": 210.0,
                            "stage2.fault_frequency_hz": 10.0}}, raising=False)
    return f


def test_simulate_command(fake, capsys, tmp_path):
    out = tmp_path / "run.npz"
    code, stdout, _ = run(["simulate", "testbed", "-o", str(out), "--duration", "0.1",
                           "--fs", "1000", "--method", "dopri5", "--channels",
                           "generator.i_q,generator.speed", "--no-progress"], capsys)
    assert code == 0, stdout
    res = load_result(out)
    assert res.channels == ["generator.i_q", "generator.speed"] and len(res.t) == 100
    assert fake.calls[-1]["method"] == "dopri5"
    assert (tmp_path / "run.png").stat().st_size > 1000


def test_simulate_command_uses_scenario_defaults(fake, capsys, tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text('[model]\npreset = "testbed"\n[simulation]\nduration = 0.02\nfs = 500.0\n')
    code, _, err = run(["simulate", str(scen), "-o", str(tmp_path / "r.npz"), "--no-plot"],
                       capsys)
    assert code == 0
    assert (fake.calls[-1]["duration"], fake.calls[-1]["fs"]) == (0.02, 500.0)
    assert "100.0%" in err  # progress bar on by default
    assert not (tmp_path / "r.png").exists()


def test_modes_command(fake, capsys, tmp_path):
    png = tmp_path / "m.png"
    code, out, _ = run(["modes", "testbed", "--png", str(png)], capsys)
    assert code == 0
    assert "450.00" in out and "f_n_hz" in out
    assert png.stat().st_size > 1000


def test_demo_with_stand_in_core(fake, monkeypatch, capsys, tmp_path):
    seen = {}

    def resonance_residual(current, angle, fs, *, mesh_frequency_hz=None,
                           fault_frequency_hz=None, **kw):
        seen.setdefault("calls", []).append((current.shape, fs, mesh_frequency_hz,
                                             fault_frequency_hz))
        return types.SimpleNamespace(fi=1e-3 * len(seen["calls"]), fi_existing=2e-3,
                                     fi_tsa=5e-4 * len(seen["calls"]),
                                     params={"n_revs": 15, "n_periods": 3})

    monkeypatch.setattr(empt.cli.simulation, "resonance_residual", resonance_residual)
    out_dir = tmp_path / "demo"
    code, out, _ = run(["demo", "--duration", "1.5", "--fs", "2000", "--out", str(out_dir),
                        "--no-progress", "--save"], capsys)
    assert code == 0, out
    # two runs of ToothFault-free and faulty testbeds, in that order
    faults = [load_result(out_dir / f"{k}.npz").model["stage2"]["faults"]
              for k in ("healthy", "faulty")]
    assert faults[0] == [] and faults[1][0]["stiffness_drop"] == 2e7
    # indicator got every phase-current sample (records start settled) and the core's frequencies
    assert seen["calls"][0] == ((3000, 3), 2000.0, 210.0, 10.0)
    # fake FIs 1e-3 and 2e-3: a ratio of 2, not above the 2x alarm
    assert "ratio" in out and "447.0 Hz" in out and "verdict: not detected" in out
    for name in ("mode_shapes.png", "current_spectrum_iq.png", "current_spectrum_phase_a.png",
                 "waveforms_healthy.png", "waveforms_faulty.png"):
        assert (out_dir / name).stat().st_size > 1000, name


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_SIMULATE, reason="empt._empt.simulate not built yet")
def test_demo_real_core(capsys, tmp_path):
    code, out, _ = run(["demo", "--duration", "1.2", "--fs", "10000", "--out",
                        str(tmp_path), "--no-progress"], capsys)
    assert code == 0
    assert (tmp_path / "current_spectrum_iq.png").exists()


def test_shipped_scenario_by_name(capsys):
    code, out, _ = run(["info", "testbed-cracked", "--toml"], capsys)
    assert code == 0 and "stiffness_drop = [30000000.0, 20000000.0]" in out
