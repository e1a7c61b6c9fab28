"""FMI co-simulation: the exported FMU through FMPy against empt.simulate, the speed ramp as an
input against the built-in ramp profile, the model description against FMPy's validation, an
exported FMU imported back as a component, and the typed errors of bad requests.

Every comparison is against a value computed another way: `empt.simulate` of the same model
(the whole run in one call, no FMI layer), its own error at the tolerance used (the distance
to a run at rtol 1e-11) as the yardstick of "to the integrator's tolerance", and for the ramp
the closed-form bound of a zero-order hold's error.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import empt
from empt import fmi
from empt.errors import InvalidOptionError, UnknownChannelError

fmpy = pytest.importorskip("fmpy")

RTOL = 1e-6
OUTPUTS = ["motor.speed", "generator.speed", "generator.i_abc", "generator.i_q",
           "stage2.ring_planet1.force"]
# the FMU's scalar variables for OUTPUTS
FMU_VARS = ["motor.speed", "generator.speed", "generator.i_abc.a", "generator.i_abc.b",
            "generator.i_abc.c", "generator.i_q", "stage2.ring_planet1.force"]
RPM = math.pi / 30


@pytest.fixture(scope="module")
def model():
    return empt.testbed("I")


@pytest.fixture(scope="module")
def fmu_path(tmp_path_factory, model):
    path = tmp_path_factory.mktemp("fmu") / "testbed.fmu"
    return fmi.export_fmu(model, path, inputs=["motor.speed_command"], outputs=OUTPUTS,
                          rtol=RTOL, settle=0.0, stop_time=0.05, step_size=1e-3)


def _columns(res, names=OUTPUTS):
    """The empt result's channels as the FMU's scalar columns."""
    cols = []
    for n in names:
        a = np.asarray(res[n])
        cols.extend([a] if a.ndim == 1 else [a[:, j] for j in range(a.shape[1])])
    return np.column_stack(cols)


def _fmu_columns(result):
    return np.column_stack([result[v] for v in FMU_VARS])


def _tolerance(model, duration, fs, **kw):
    """The integrator's own error at RTOL over the run: per column, the largest distance of
    a run at RTOL from one at 1e-11 (two runs each that far from the truth differ by at most
    twice it)."""
    a = _columns(empt.simulate(model, duration=duration, fs=fs, rtol=RTOL, channels=OUTPUTS,
                               settle=0, **kw))
    ref = _columns(empt.simulate(model, duration=duration, fs=fs, rtol=1e-11, channels=OUTPUTS,
                                 settle=0, **kw))
    return a, ref, np.max(np.abs(a - ref), axis=0)


@pytest.mark.parametrize("step", [20e-6, 1e-3])
def test_fmu_with_constant_input_matches_simulate(model, fmu_path, step):
    duration = 0.05
    # a constant command other than the model's 600 rpm: the FMU starts on its operating point
    cmd = 650 * RPM
    # (the load bank keeps its resistance: the testbed's is set by the torque at 600 rpm)
    r_load = {i["name"]: i["start"] for i in fmi.model_inputs(model)}["generator.load_resistance"]
    direct = model.with_overrides({"motor.drive.speed": {"kind": "constant", "rpm": 650.0},
                                   "generator.drive": {"kind": "resistive_load",
                                                       "resistance": r_load}})
    sim, ref, err = _tolerance(direct, duration, 1 / step)
    signal = np.array([(0.0, cmd), (duration, cmd)],
                      dtype=[("time", np.float64), ("motor.speed_command", np.float64)])
    r = fmpy.simulate_fmu(str(fmu_path), start_time=0.0, stop_time=duration, step_size=step,
                          output_interval=step, input=signal, output=FMU_VARS, validate=True)
    assert len(r) == len(sim)
    np.testing.assert_allclose(r["time"], np.arange(len(sim)) * step, rtol=0, atol=1e-12)
    got = _fmu_columns(r)
    diff = np.max(np.abs(got - sim), axis=0)
    scale = np.max(np.abs(ref), axis=0)
    # within twice the integrator's own error at RTOL (and rounding)
    assert np.all(diff <= 2 * err + 1e-12 * scale), (diff, err)
    # and the run is the commanded one: 650 rpm on the motor
    assert abs(np.mean(r["motor.speed"]) - cmd) < 1e-3 * cmd


def test_speed_ramp_input_reaches_the_state_of_the_ramp_profile(model, fmu_path):
    """FMPy samples the ramp at each communication point and the FMU holds it over the step: a
    staircase, which is the ramp delayed by half a step plus a zero-mean sawtooth of amplitude
    `rate * step / 2`. After the ramp the two runs command the same speed and have turned the
    same nominal angle; what is left of the sawtooth is bounded by its amplitude."""
    step, duration = 20e-6, 0.1
    start, ramp, w0, w1 = 0.02, 0.05, 600.0, 700.0
    t_in = np.array([0.0, start, start + ramp, duration])
    w_in = np.array([w0, w0, w1, w1]) * RPM
    signal = np.array(list(zip(t_in, w_in)),
                      dtype=[("time", np.float64), ("motor.speed_command", np.float64)])
    r = fmpy.simulate_fmu(str(fmu_path), start_time=0.0, stop_time=duration, step_size=step,
                          output_interval=step, input=signal, output=FMU_VARS)
    built_in = model.with_overrides({"motor.drive.speed": {
        "kind": "ramp", "from_rpm": w0, "to_rpm": w1, "start": start + step / 2,
        "duration": ramp}})
    res = empt.simulate(built_in, duration=duration, fs=1 / step, rtol=RTOL, channels=OUTPUTS,
                        settle=0)
    sim = _columns(res)
    got = _fmu_columns(r)
    sawtooth = (w1 - w0) * RPM / ramp * step / 2
    # the end state: speeds within the sawtooth's amplitude (times the gear ratio for the
    # generator, whose speed is the motor's times kappa)
    kappa = float(np.mean(res["generator.speed"]) / np.mean(res["motor.speed"]))
    assert abs(got[-1, 0] - sim[-1, 0]) <= sawtooth
    assert abs(got[-1, 1] - sim[-1, 1]) <= sawtooth * abs(kappa)
    # (and the ramp did move the drive: more than half-way to the new command by the end)
    assert got[-1, 0] - w0 * RPM > 0.5 * (w1 - w0) * RPM
    # the load current and the mesh force to the same relative accuracy as the speed command
    rel = sawtooth / (w1 * RPM)
    for j in (2, 3, 4, 5, 6):
        assert abs(got[-1, j] - sim[-1, j]) <= 10 * rel * np.max(np.abs(sim[:, j])), j


def test_model_description_validates(fmu_path):
    md = fmpy.read_model_description(str(fmu_path), validate=True)
    assert md.fmiVersion == "3.0"
    assert md.coSimulation is not None
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmu_path)) == []
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["generator.speed"] == "rad/s"
    assert units["generator.i_abc.a"] == "A"
    assert units["stage2.ring_planet1.force"] == "N"
    assert units["motor.speed_command"] == "rad/s"
    causality = {v.name: v.causality for v in md.modelVariables}
    assert causality["motor.speed_command"] == "input"
    assert causality["rtol"] == "parameter" and causality["method"] == "parameter"
    assert {u.name for u in md.unitDefinitions} >= {"rad/s", "A", "N"}


def test_solver_options_are_parameters(model, fmu_path):
    """`rtol` and `method` set as FMU parameters are the integrator's: the FMU at tsit5 and
    rtol 1e-9 matches empt.simulate at those options more closely than at the defaults."""
    duration, step = 0.02, 1e-3
    r = fmpy.simulate_fmu(str(fmu_path), stop_time=duration, step_size=step, output=FMU_VARS,
                          start_values={"rtol": 1e-9, "method": "tsit5"})
    tight = _columns(empt.simulate(model, duration=duration, fs=1 / step, rtol=1e-9,
                                   method="tsit5", channels=OUTPUTS, settle=0))
    loose = _columns(empt.simulate(model, duration=duration, fs=1 / step, rtol=1e-3,
                                   channels=OUTPUTS, settle=0))
    got = _fmu_columns(r)
    force = 6  # the mesh force
    assert np.max(np.abs(got[:, force] - tight[:, force])) < np.max(np.abs(loose[:, force] - tight[:, force]))


def test_exported_fmu_imported_back_reproduces_the_direct_simulation(model, fmu_path):
    duration, step = 0.05, 1e-3
    rec = [f"tb.{v}" for v in FMU_VARS]
    res = empt.cosimulate(None, {"tb": fmu_path}, duration=duration, step=step, record=rec)
    sim, ref, err = _tolerance(model, duration, 1 / step)
    got = np.column_stack([res[r] for r in rec])
    assert got.shape == sim.shape
    diff = np.max(np.abs(got - sim), axis=0)
    assert np.all(diff <= 2 * err + 1e-12 * np.max(np.abs(ref), axis=0)), (diff, err)


@pytest.mark.parametrize("direction", ["model to FMU", "FMU to model"])
def test_cosimulation_exchanges_values_both_ways(model, fmu_path, direction):
    """One side's measured motor speed commands the other side's motor at every communication
    step (a zero-order hold of a signal that stays within its ripple of 600 rpm): the driven
    side's generator speed stays within that ripple, scaled by the gear ratio, of the side
    that runs on its own 600 rpm command."""
    duration, step = 0.03, 1e-4
    if direction == "model to FMU":
        link, free, driven = ("motor.speed", "tb.motor.speed_command"), "", "tb."
    else:
        link, free, driven = ("tb.motor.speed", "motor.speed_command"), "tb.", ""
    res = empt.cosimulate(model, {"tb": fmu_path}, duration=duration, step=step,
                          connections=[link],
                          record=[f"{free}motor.speed", f"{free}generator.speed",
                                  f"{driven}generator.speed"], settle=0)
    w = 600 * RPM
    ripple = np.max(np.abs(res[f"{free}motor.speed"] - w))
    assert ripple > 0
    direct = res[f"{free}generator.speed"]
    kappa = float(np.mean(direct) / w)
    moved = np.max(np.abs(res[f"{driven}generator.speed"] - direct))
    assert 0 < moved <= 2 * ripple * abs(kappa) + 1e-9


def test_session_in_pieces_matches_one_run(model):
    s = empt.Session(model, rtol=RTOL, settle=0)
    pieces = []
    for k in range(1, 11):
        s.advance_to(k * 1e-3)
        pieces.append(s.values(["generator.speed", "stage2.ring_planet1.force"]))
    sim, ref, err = (lambda a: a)(_tolerance(model, 0.01, 1e3))
    # columns 1 (generator.speed) and 6 (the force) of OUTPUTS' flattening
    got = np.array(pieces)
    want = sim[1:, [1, 6]]
    assert np.all(np.abs(got - want) <= 2 * err[[1, 6]] + 1e-12)


def test_bad_requests_are_typed_errors(model, tmp_path):
    with pytest.raises(InvalidOptionError) as e:
        fmi.export_fmu(model, tmp_path / "x.fmu", inputs=["motor.torque"])
    assert e.value.field == "inputs" and "motor.speed_command" in e.value.allowed
    with pytest.raises(UnknownChannelError) as e:
        fmi.export_fmu(model, tmp_path / "x.fmu", outputs=["generator.sped"])
    assert "generator.speed" in e.value.suggestions
    with pytest.raises(InvalidOptionError) as e:
        fmi.export_fmu(model, tmp_path / "x.fmu", fmi_version="1.0")
    assert e.value.field == "fmi_version"
    with pytest.raises(InvalidOptionError) as e:
        fmi.export_fmu(model, tmp_path / "x.fmu", rtol=0.0)
    assert e.value.field == "rtol"
    s = empt.Session(model, settle=0)
    with pytest.raises(InvalidOptionError) as e:
        s.set_input("generator.load_resistance", -1.0)
    assert e.value.field == "generator.load_resistance" and "1e-6" in e.value.allowed
    with pytest.raises(InvalidOptionError):
        s.advance_to(-1.0)


def test_fmu_errors_are_fmi_errors_not_crashes(fmu_path):
    """A bad parameter in the FMU is fmi3Error with the field named in the log; the process
    lives on."""
    messages = []

    def logger(*args):
        messages.append(" ".join(a.decode() if isinstance(a, bytes) else str(a) for a in args))

    with pytest.raises(Exception):
        fmpy.simulate_fmu(str(fmu_path), stop_time=0.01, step_size=1e-3,
                          start_values={"rtol": 5.0}, logger=logger)
    assert any("rtol" in m and "1e-14" in m for m in messages), messages
    # a communication point that is not the FMU's time (a rollback) is refused the same way
    from fmpy.fmi3 import FMU3Slave
    md = fmpy.read_model_description(str(fmu_path))
    d = fmpy.extract(str(fmu_path))
    f = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="x")
    f.instantiate(logMessage=logger)
    f.enterInitializationMode(startTime=0.0, stopTime=0.01)
    f.exitInitializationMode()
    f.doStep(0.0, 1e-3)
    with pytest.raises(Exception):
        f.doStep(0.0, 1e-3)
    assert any("currentCommunicationPoint" in m for m in messages)
    f.terminate()
    f.freeInstance()


def test_cli_fmu(tmp_path, capsys):
    from empt.cli import main
    out = tmp_path / "gearbox.fmu"
    assert main(["fmu", "testbed", "-o", str(out), "--inputs", "motor.speed_command",
                 "--outputs", "generator.speed,generator.i_abc", "--settle", "0"]) == 0
    md = fmpy.read_model_description(str(out), validate=True)
    assert {v.name for v in md.modelVariables} >= {"generator.speed", "generator.i_abc.c",
                                                   "motor.speed_command"}
    assert main(["fmu", "testbed", "--list"]) == 0
    text = capsys.readouterr().out
    assert "generator.load_resistance" in text and "stage2.ring_planet1.force" in text


def test_a_faulty_scenario_file_exports_and_matches_simulate(tmp_path):
    """A shipped scenario with its tooth fault (testbed-cracked), outputs by default (the
    core's default set), against empt.simulate with the same pre-roll."""
    model = fmi.as_model("testbed-cracked")
    path = fmi.export_fmu(model, tmp_path / "cracked.fmu", rtol=RTOL,
                          outputs=["generator.i_q", "stage2.ring_planet1.force"])
    duration, step = 0.05, 1e-3
    r = fmpy.simulate_fmu(str(path), stop_time=duration, step_size=step, output_interval=step,
                          output=["generator.i_q", "stage2.ring_planet1.force"])
    names = ["generator.i_q", "stage2.ring_planet1.force"]
    sim = empt.simulate(model, duration=duration, fs=1 / step, rtol=RTOL, channels=names)
    ref = empt.simulate(model, duration=duration, fs=1 / step, rtol=1e-11, channels=names)
    for n in names:
        err = np.max(np.abs(sim[n] - ref[n]))
        assert np.max(np.abs(r[n] - sim[n])) <= 2 * err + 1e-12 * np.max(np.abs(ref[n])), n
    # the default outputs are the core's default set
    md = fmpy.read_model_description(str(fmi.export_fmu(model, tmp_path / "d.fmu", settle=0)))
    outs = {v.name for v in md.modelVariables if v.causality == "output"}
    defaults = {c[0] for c in fmi.channel_units(model) if c[3]}
    assert "generator.i_abc.a" in outs and "generator.speed" in outs
    assert {o.rsplit(".", 1)[0] if o not in defaults else o for o in outs} == defaults


def test_a_load_step_settles_on_the_operating_point_of_the_new_load(model, tmp_path):
    """The generator's load resistance as input, stepped from the testbed's 16.69 Ohm to
    20 Ohm at 0.05 s: a carrier revolution (0.4 s) ending 1.45 s later, the mean generator
    currents are the steady operating point of the testbed built with 20 Ohm (the core's
    closed form), to within the transient left after the slowest mode's decay."""
    path = fmi.export_fmu(model, tmp_path / "load.fmu", inputs=["generator.load_resistance"],
                          outputs=["generator.i_d", "generator.i_q"], rtol=RTOL, settle=0.0)
    r0 = {i["name"]: i["start"] for i in fmi.model_inputs(model)}["generator.load_resistance"]
    t_step, t_end, r1, step = 0.05, 1.5, 20.0, 1e-3
    signal = np.array([(0.0, r0), (t_step - step / 2, r0), (t_step - step / 2, r1), (t_end, r1)],
                      dtype=[("time", float), ("generator.load_resistance", float)])
    r = fmpy.simulate_fmu(str(path), stop_time=t_end, step_size=step, output_interval=step,
                          input=signal, output=["generator.i_d", "generator.i_q"])
    new = model.with_overrides({"generator.drive": {"kind": "resistive_load", "resistance": r1}})
    op0 = model.summary()["operating_point"]
    op1 = new.summary()["operating_point"]
    import empt._empt as core
    rate = core.settle_time(model.to_json())[1]          # slowest decay rate (1/s)
    window = r["time"] >= t_end - 0.4 - 1e-9
    for k in ("i_d", "i_q"):
        jump = abs(op1[f"generator.{k}"] - op0[f"generator.{k}"])
        left = jump * math.exp(-rate * (t_end - 0.4 - t_step))
        mean = float(np.mean(r[f"generator.{k}"][window]))
        assert jump > 0.1
        assert abs(mean - op1[f"generator.{k}"]) <= left + 1e-3 * jump, (k, mean, op1)


def test_fmi2_export_validates_runs_and_imports_back(model, tmp_path):
    """The same runtime as an FMI 2.0 co-simulation FMU: FMPy's validation, a run with a
    constant input against empt.simulate, and the FMI 2.0 import path of empt.cosimulate."""
    path = fmi.export_fmu(model, tmp_path / "tb2.fmu", fmi_version="2.0",
                          inputs=["motor.speed_command"], outputs=OUTPUTS, rtol=RTOL, settle=0.0)
    md = fmpy.read_model_description(str(path), validate=True)
    assert md.fmiVersion == "2.0"
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(path)) == []
    duration, step = 0.02, 1e-3
    sim, ref, err = _tolerance(model, duration, 1 / step)
    cmd = 600 * RPM
    signal = np.array([(0.0, cmd), (duration, cmd)],
                      dtype=[("time", np.float64), ("motor.speed_command", np.float64)])
    r = fmpy.simulate_fmu(str(path), stop_time=duration, step_size=step, output_interval=step,
                          input=signal, output=FMU_VARS)
    diff = np.max(np.abs(_fmu_columns(r) - sim), axis=0)
    assert np.all(diff <= 2 * err + 1e-12 * np.max(np.abs(ref), axis=0)), (diff, err)
    rec = [f"tb.{v}" for v in FMU_VARS]
    res = empt.cosimulate(None, {"tb": path}, duration=duration, step=step, record=rec)
    got = np.column_stack([res[x] for x in rec])
    assert np.all(np.max(np.abs(got - sim), axis=0) <= 2 * err + 1e-12 * np.max(np.abs(ref), axis=0))


def _brake_rig(mean=-5.0):
    """A model built from components: a speed-controlled PMSM, a shaft, a drum, a brake
    torque on the drum."""
    return empt.Model({"name": "brake-rig", "components": [
        {"type": "pmsm", "name": "motor", "pole_pairs": 2, "rs": 1.28, "ld": 0.039,
         "lq": 0.1604, "flux_linkage": 0.66, "inertia": 0.013,
         "drive": {"kind": "vector_control", "v_max": 600.0,
                   "speed": {"kind": "constant", "rpm": 600.0}}},
        {"type": "inertia", "name": "drum", "inertia": 0.05},
        {"type": "coupling", "name": "shaft", "between": ["motor", "drum"], "stiffness": 2000.0,
         "damping": 0.5},
        {"type": "torque_source", "name": "brake", "port": "drum", "mean": mean}]})


def test_a_component_model_with_a_torque_input(tmp_path):
    """The brake torque as input, stepped from 5 to 8 N.m: 1.5 s later the motor's i_q is the
    operating point of the rig built with 8 N.m (the core's torque balance), to within what
    the slowest mode leaves of the jump."""
    rig = _brake_rig()
    path = fmi.export_fmu(rig, tmp_path / "rig.fmu", inputs=["brake.torque"],
                          outputs=["motor.i_q", "shaft.torque"], rtol=RTOL, settle=0.0)
    t_step, t_end, step = 0.05, 1.55, 1e-3
    signal = np.array([(0.0, -5.0), (t_step - step / 2, -5.0), (t_step - step / 2, -8.0),
                       (t_end, -8.0)], dtype=[("time", float), ("brake.torque", float)])
    r = fmpy.simulate_fmu(str(path), stop_time=t_end, step_size=step, output_interval=step,
                          input=signal, output=["motor.i_q", "shaft.torque"])
    op0 = rig.summary()["operating_point"]
    op1 = _brake_rig(-8.0).summary()["operating_point"]
    import empt._empt as core
    rate = core.settle_time(rig.to_json())[1]
    jump = abs(op1["motor.i_q"] - op0["motor.i_q"])
    left = jump * math.exp(-rate * (t_end - t_step))
    assert jump > 1.0
    assert abs(r["motor.i_q"][0] - op0["motor.i_q"]) < 1e-9 * jump
    assert abs(r["motor.i_q"][-1] - op1["motor.i_q"]) <= left + 1e-4 * jump
    # the shaft carries the brake torque
    assert abs(r["shaft.torque"][-1] - 8.0) <= 8.0 * math.exp(-rate * (t_end - t_step)) + 1e-3


def test_the_fmu_runs_in_a_c_host_without_python(fmu_path, model, tmp_path):
    """tests/data/fmi3_host.c, a master in C, dlopens the FMU's binary (RTLD_NOW: every symbol
    it needs resolved from the C library alone) and steps it: the same numbers as
    empt.simulate, and a step from the wrong time is fmi3Error."""
    import shutil
    import subprocess
    import zipfile
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    host = tmp_path / "host"
    subprocess.run([cc, "-O1", "-o", str(host), str(Path(__file__).parent / "data" / "fmi3_host.c"),
                    "-ldl"], check=True)
    d = tmp_path / "x"
    with zipfile.ZipFile(fmu_path) as z:
        z.extractall(d)
    md = fmpy.read_model_description(str(fmu_path))
    lib = next((d / "binaries" / "x86_64-linux").glob("*.so"))
    n, step = 20, 1e-3
    p = subprocess.run([str(host), str(lib), str(d / "resources") + "/", md.guid, str(n), str(step),
                        str(len(FMU_VARS))], capture_output=True, text=True, env={})
    assert p.returncode == 0, p.stderr
    assert "currentCommunicationPoint" in p.stderr
    got = np.array([[float(x) for x in line.split()] for line in p.stdout.splitlines()])
    sim, ref, err = _tolerance(model, n * step, 1 / step)
    np.testing.assert_allclose(got[:, 0], np.arange(1, n + 1) * step, rtol=0, atol=1e-12)
    diff = np.max(np.abs(got[:, 1:] - sim[1:]), axis=0)
    assert np.all(diff <= 2 * err + 1e-12 * np.max(np.abs(ref), axis=0)), (diff, err)


def test_a_speed_source_speed_input_rings_as_the_closed_form(tmp_path):
    """The speed of the speed source that defines the nominal rotation as an FMU input: a step
    of dw at t0 leaves the driven inertia's speed continuous, and after it the shaft rings as
    the closed form of an inertia on a damped shaft, speed_b = w2 - dw exp(-zeta w tau)
    (cos(wd tau) - zeta w / wd sin(wd tau))."""
    j, k, c = 0.005, 1.0e4, 0.5
    rig = empt.Model({"name": "driven inertia", "components": [
        {"type": "speed_source", "name": "drive", "speed": {"kind": "constant", "rpm": 600.0}},
        {"type": "inertia", "name": "b", "inertia": j},
        {"type": "coupling", "name": "shaft", "between": ["drive", "b"], "stiffness": k, "damping": c}]})
    assert "drive.speed_command" in [i["name"] for i in fmi.model_inputs(rig)]
    path = fmi.export_fmu(rig, tmp_path / "driven.fmu", inputs=["drive.speed_command"], outputs=["b.speed"],
                          rtol=1e-10, settle=0.0)
    w1, dw = 20 * math.pi, 10.0
    t0, t_end, step = 0.05, 0.25, 1e-3
    # FMPy ends a communication step on the signal's breakpoint: the step is at t0
    signal = np.array([(0.0, w1), (t0, w1), (t0, w1 + dw), (t_end, w1 + dw)],
                      dtype=[("time", float), ("drive.speed_command", float)])
    r = fmpy.simulate_fmu(str(path), stop_time=t_end, step_size=step, output_interval=step,
                          input=signal, output=["b.speed"])
    w = math.sqrt(k / j)
    zeta = c / (2 * math.sqrt(k * j))
    wd = w * math.sqrt(1 - zeta ** 2)
    tau = r["time"] - t0
    after = tau > 1e-9
    want = w1 + dw - dw * np.exp(-zeta * w * tau) * (np.cos(wd * tau) - zeta * w / wd * np.sin(wd * tau))
    assert np.max(np.abs(r["b.speed"][after] - want[after])) < 1e-5 * dw
    assert np.max(np.abs(r["b.speed"][~after] - w1)) < 1e-9 * w1
