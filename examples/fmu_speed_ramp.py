"""The thesis testbed as an FMI 3.0 co-simulation FMU, driven from FMPy with a speed ramp
(docs/fmi.md, "Worked example").

    pip install -e '.[fmi]'
    python examples/fmu_speed_ramp.py

Exports the testbed at condition I with the motor's speed command as input, runs it in FMPy
with a 600 -> 700 rpm ramp from 0.2 s over 0.3 s (communication step 1 ms, 1 s in all, after
the 1.15 s pre-roll), and compares the end state with the built-in ramp profile
(`profile = {kind = "ramp"}`) delayed by half a communication step, which is what FMPy's
sampled-and-held input is on average.
"""
import math
import time

import numpy as np

import empt

RPM = math.pi / 30
STEP, DURATION = 1e-3, 1.0
START, RAMP, W0, W1 = 0.2, 0.3, 600.0, 700.0
OUTPUTS = ["motor.speed", "generator.speed", "generator.i_abc", "stage2.ring_planet1.force"]


def main() -> None:
    import fmpy

    model = empt.testbed("I")
    path = empt.export_fmu(model, "testbed.fmu", inputs=["motor.speed_command"],
                           outputs=OUTPUTS, rtol=1e-6, stop_time=DURATION, step_size=STEP)
    md = fmpy.read_model_description(str(path), validate=True)
    print(f"wrote {path}: FMI {md.fmiVersion}, {len(md.modelVariables)} variables")
    for v in md.modelVariables:
        print(f"  {v.valueReference:>5} {v.causality:<11} {v.name:<28} {v.unit or ''}")

    # the speed command: FMPy interpolates this table at each communication point
    t = [0.0, START, START + RAMP, DURATION]
    w = [W0 * RPM, W0 * RPM, W1 * RPM, W1 * RPM]
    signal = np.array(list(zip(t, w)), dtype=[("time", float), ("motor.speed_command", float)])
    names = ["motor.speed", "generator.speed", "generator.i_abc.a", "stage2.ring_planet1.force"]
    wall = time.perf_counter()
    r = fmpy.simulate_fmu(str(path), stop_time=DURATION, step_size=STEP, input=signal,
                          output=names)
    wall = time.perf_counter() - wall
    print(f"FMPy: {len(r)} communication points in {wall:.2f} s wall")

    ramp = model.with_overrides({"motor.drive.speed": {
        "kind": "ramp", "from_rpm": W0, "to_rpm": W1, "start": START + STEP / 2,
        "duration": RAMP}})
    res = empt.simulate(ramp, duration=DURATION, fs=1 / STEP, rtol=1e-6, channels=OUTPUTS)
    built_in = {"motor.speed": res["motor.speed"][-1], "generator.speed": res["generator.speed"][-1],
                "generator.i_abc.a": res["generator.i_abc"][-1, 0],
                "stage2.ring_planet1.force": res["stage2.ring_planet1.force"][-1]}
    print(f"at t = {DURATION} s            FMU (FMPy)     built-in ramp   difference")
    for n in names:
        a, b = float(r[n][-1]), float(built_in[n])
        print(f"  {n:<26} {a:>14.6f} {b:>14.6f} {a - b:>12.3e}")
    saw = (W1 - W0) * RPM / RAMP * STEP / 2
    print(f"zero-order hold sawtooth amplitude (rate x step / 2): {saw:.3e} rad/s")

    # a constant command through FMPy against empt.simulate, 0.2 s, at two communication steps
    print("constant command, 0.2 s: largest |FMU - empt.simulate| over the run")
    for step in (20e-6, 1e-3):
        const = np.array([(0.0, W0 * RPM), (0.2, W0 * RPM)],
                         dtype=[("time", float), ("motor.speed_command", float)])
        wall = time.perf_counter()
        r = fmpy.simulate_fmu(str(path), stop_time=0.2, step_size=step, output_interval=step,
                              input=const, output=names)
        wall = time.perf_counter() - wall
        w2 = time.perf_counter()
        res = empt.simulate(model, duration=0.2, fs=1 / step, rtol=1e-6, channels=OUTPUTS)
        w2 = time.perf_counter() - w2
        direct = [res["motor.speed"], res["generator.speed"], res["generator.i_abc"][:, 0],
                  res["stage2.ring_planet1.force"]]
        diffs = "  ".join(f"{n} {np.max(np.abs(r[n] - d)):.2e}" for n, d in zip(names, direct))
        print(f"  step {step * 1e6:g} us: {diffs}; wall FMPy {wall:.2f} s, simulate {w2:.2f} s")


if __name__ == "__main__":
    main()
