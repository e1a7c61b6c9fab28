"""Benchmark: the faulty testbed (condition I, annulus crack 2e7 N/m) for 1 s at 50 kHz output,
empt (both integrators, several tolerances / steps) side by side with scipy ``solve_ivp`` (RK45,
DOP853, LSODA, Radau) on the numpy right-hand side of :mod:`benches.numpy_testbed`, with and
without the mesh switches as events. Every run's accuracy is measured against a converged
reference (empt dopri5 at rtol 1e-11, itself checked against the numba RK4 baseline with located
switches at a 0.5 us step): the RMS error of the stage-2 ring-mesh force over its RMS ripple,
and the error of the generator phase-current spectrum in the 400-500 Hz band.

    python -m benches.bench_testbed [--duration 1] [--repeat 3] [--max-wall 60] [--quick]

Writes benches/results/bench_testbed.json and prints a markdown table. Timings are wall
clock, minimum of `--repeat` runs for empt (scipy runs once: they take seconds to minutes); model
setup, the reference and the error measures are outside the clock.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from .common import CHANNELS, CURRENT, FORCE, FS, errors, machine, model, reference, run_empt, save
from .numpy_testbed import NumpyTestbed, WallClockExceeded, solve_ivp_run


def check_numpy_model(tb, m, duration=0.02):
    """The numpy equations against the core: same steady state, and a 20 ms run of scipy DOP853
    with located switches at rtol 1e-10 against empt dopri5 at rtol 1e-11."""
    _, res = run_empt(m, duration, "dopri5", rtol=1e-11)
    t, Y, K, _ = solve_ivp_run(tb, duration, FS, "DOP853", 1e-10, located=True)
    e = tb.element_names.index("stage2.ring_planet1")
    F = mesh_force(tb, Y, K[:, e], e)
    Fe = np.asarray(res[FORCE])
    err = float(np.sqrt(np.mean((F - Fe) ** 2)) / np.std(Fe))
    ia = tb.generator_currents(t, Y)[:, 0]
    di = float(np.abs(ia - np.asarray(res[CURRENT])[:, 0]).max())
    return {"force_rms_over_ripple": err, "i_a_max_abs_A": di, "force_t0_numpy": float(F[0]),
            "force_t0_empt": float(Fe[0]), "resistance_numpy": tb.gen["R"],
            "resistance_empt": m.summary()["operating_point"]["generator.resistance"]}


def mesh_force(tb, Y, k, e):
    n = tb.n_free
    return k * (Y[:, :n] @ tb.A[e]) + tb.C[e] * (Y[:, n:2 * n] @ tb.A[e])


def stiffness_from_state(tb, t, Y, e):
    return np.array([tb.stiffness(tb.segments(tt, yy, nudge=False))[e] for tt, yy in zip(t, Y)])


def empt_runs(m, duration, ref, repeat, quick):
    rows = []
    dopri = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8] if not quick else [1e-4, 1e-6]
    galpha = [40e-6, 20e-6, 10e-6, 5e-6, 2.5e-6] if not quick else [20e-6, 5e-6]
    for rtol in dopri:
        rows.append(one_empt(m, duration, ref, repeat, "dopri5", rtol=rtol))
    for dt in galpha:
        rows.append(one_empt(m, duration, ref, repeat, "galpha", dt=dt))
    return rows


def one_empt(m, duration, ref, repeat, method, rtol=None, dt=None):
    wall, res = run_empt(m, duration, method, rtol=rtol, dt=dt, repeat=repeat)
    ef, es = errors(np.asarray(res[FORCE]), np.asarray(res[CURRENT])[:, 0], ref)
    label = f"empt {method} " + (f"rtol {rtol:g}" if rtol else f"dt {dt * 1e6:g} us")
    row = {"solver": label, "family": f"empt {method}", "wall_s": wall, "rtf": duration / wall,
           "force_err": ef, "band_err": es, "steps": res.stats["steps"], "rhs": res.stats["rhs"],
           "events": res.stats["events"], "located": res.stats["located"], "duration": duration}
    print(fmt(row), flush=True)
    return row


def scipy_runs(tb, duration, ref, max_wall, quick):
    e = tb.element_names.index("stage2.ring_planet1")
    configs = [("RK45", 1e-4, False), ("RK45", 1e-6, False), ("DOP853", 1e-6, False), ("DOP853", 1e-8, False),
               ("LSODA", 1e-6, False), ("Radau", 1e-6, False),
               ("RK45", 1e-6, True), ("DOP853", 1e-6, True), ("DOP853", 1e-8, True)]
    if quick:
        configs = [("RK45", 1e-6, False), ("DOP853", 1e-6, True)]
    rows = []
    for method, rtol, located in configs:
        label = f"scipy {method} rtol {rtol:g}" + (" + events" if located else "")
        row = {"solver": label, "family": f"scipy {method}" + (" events" if located else ""), "duration": duration}
        t0 = time.perf_counter()
        try:
            t, Y, K, info = solve_ivp_run(tb, duration, FS, method, rtol, located=located, max_wall=max_wall)
        except WallClockExceeded as exc:
            reached = float(exc.args[0])
            row.update(skipped=f"stopped after {max_wall:g} s wall at t = {reached:.4f} s simulated",
                       wall_s=float("nan"), rtf=reached / max_wall,
                       wall_extrapolated_s=max_wall * duration / max(reached, 1e-9))
            print(f"| {label} | stopped after {max_wall:g} s at t = {reached:.4f} s "
                  f"(extrapolated {row['wall_extrapolated_s']:.0f} s) | | | |", flush=True)
            rows.append(row)
            continue
        except Exception as exc:  # a failing solver is a result, not a crash
            row.update(skipped=f"failed: {exc}", wall_s=float("nan"), rtf=float("nan"))
            print(f"| {label} | failed: {exc} | | | |", flush=True)
            rows.append(row)
            continue
        wall = time.perf_counter() - t0
        k = K[:, e] if K is not None else stiffness_from_state(tb, t, Y, e)
        F = mesh_force(tb, Y, k, e)
        ia = tb.generator_currents(t, Y)[:, 0]
        ef, es = errors(F, ia, ref)
        row.update(wall_s=wall, rtf=duration / wall, force_err=ef, band_err=es, nfev=info["nfev"],
                   restarts=info["restarts"])
        print(fmt(row), flush=True)
        rows.append(row)
    return rows


def fmt(r):
    extra = f"steps {r['steps']}, events {r['events']}" if "steps" in r else f"nfev {r.get('nfev')}"
    return (f"| {r['solver']} | {r['wall_s']:.3f} | {r['rtf']:.1f} | {r['force_err']:.2e} | "
            f"{r['band_err']:.2e} | {extra} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-wall", type=float, default=60.0)
    ap.add_argument("--quick", action="store_true", help="two configurations per family")
    ap.add_argument("--no-scipy", action="store_true")
    a = ap.parse_args(argv)
    m = model()
    tb = NumpyTestbed(m.spec)
    print(f"machine: {machine()}", flush=True)
    chk = check_numpy_model(tb, m)
    print(f"numpy model vs core (20 ms, DOP853+events rtol 1e-10 vs empt dopri5 rtol 1e-11): "
          f"force RMS error / ripple {chk['force_rms_over_ripple']:.2e}, i_a max error "
          f"{chk['i_a_max_abs_A']:.2e} A", flush=True)
    ref = reference(a.duration)
    refcheck = check_reference(tb, ref, a.duration)
    print(f"reference (empt dopri5 rtol 1e-11, {float(ref['wall']):.2f} s) vs numba RK4 + located "
          f"switches at 0.5 us: force {refcheck['force_err']:.2e}, band {refcheck['band_err']:.2e}", flush=True)
    print("\n| solver | wall (s) | x real time | mesh-force error / ripple | 400-500 Hz current error | work |")
    print("|---|---|---|---|---|---|", flush=True)
    rows = empt_runs(m, a.duration, ref, a.repeat, a.quick)
    if not a.no_scipy:
        rows += scipy_runs(tb, a.duration, ref, a.max_wall, a.quick)
    save("bench_testbed", {"duration": a.duration, "fs": FS, "channels": CHANNELS, "check": chk,
                           "reference_check": refcheck, "rows": rows})


def check_reference(tb, ref, duration):
    """The reference against the independent numba RK4 with located switches at 0.5 us."""
    from . import numba_testbed as nt

    nt.warm_up(tb)
    t, Y, K, steps, events = nt.run(tb, duration, FS, steps_per_sample=40)
    e = tb.element_names.index("stage2.ring_planet1")
    F = mesh_force(tb, Y, K, e)
    ef, es = errors(F, tb.generator_currents(t, Y)[:, 0], ref)
    return {"force_err": ef, "band_err": es, "rk4_steps": int(steps), "rk4_events": int(events)}


if __name__ == "__main__":
    sys.exit(main())
