"""Benchmark: the whole Fig 4.9 study (4 parameters x 5 values = 20 simulations), empt's simulator
side by side with scipy ``solve_ivp`` on the same 2-DOF model with located contact events.

The scipy model is written here independently of the core (deviation coordinates about the mean
rotation, terminal events at xi = +-b, restart in the new contact state). Both runs share the
post-processing (empt.rattle.impact_statistics) so the timings compare integrators only; the
study setup (descriptions, analytic values) is done before the clock starts.

    python benches/bench_rattle.py [--duration 1.0] [--settle 0.5] [--fs 500e3] [--scipy-only]
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

import empt._empt as core
import empt.rattle as rattle


class ScipyRig:
    """Flywheel speed source -> clutch -> pinion | dead-zone mesh | wheel with drag (4.4-4.6)."""

    def __init__(self, spec):
        comp = {c["name"]: c for c in spec["components"]}
        src, clutch, g = comp["flywheel"], comp["clutch"], comp["gears"]
        self.w_m = src["speed"]["rpm"] * math.pi / 30.0
        self.dw = src["fluctuation"]
        self.order = src["fluctuation_order"]
        self.r_p, self.r_w = g["base_radius_pinion"], g["base_radius_wheel"]
        self.i_p, self.i_w = g["inertia_pinion"], g["inertia_wheel"]
        self.k_g, self.c_g = g["mesh"]["stiffness"]["k"], g["mesh"]["damping"]
        self.b = g["mesh"]["half_backlash"]
        self.k_c = clutch["stiffness"]
        # (2.5) with the source side infinite: c = 2 xi sqrt(k J_pinion)
        self.c_c = clutch.get("damping") or 2.0 * clutch["damping_ratio"] * math.sqrt(self.k_c * self.i_p)
        self.w_w = self.w_m * self.r_p / self.r_w
        # wheel drag from the core's drag laws, tabulated once (smooth in speed)
        grid = np.linspace(0.0, 3.0 * self.w_w, 3001)
        table = np.zeros_like(grid)
        for c in spec["components"]:
            if c["type"] == "drag" and c["port"] == "gears.wheel":
                table += core.drag_torque(json.dumps(c["model"]), grid)
        self._grid, self._drag = grid, table
        self.big = self.order * self.w_m

    def drag(self, w):
        return np.sign(w) * np.interp(abs(w), self._grid, self._drag)

    def rhs(self, t, y, mode):
        phi_p, om_p, phi_w, om_w = y
        phi_f = self.dw / self.big * math.sin(self.big * t)
        om_f = self.dw * math.cos(self.big * t)
        xi = self.r_p * phi_p - self.r_w * phi_w
        dxi = self.r_p * om_p - self.r_w * om_w
        force = 0.0 if mode == 0 else self.k_g * (xi - mode * self.b) + self.c_g * dxi
        t_clutch = self.k_c * (phi_f - phi_p) + self.c_c * (om_f - om_p)
        return [om_p, (t_clutch - self.r_p * force) / self.i_p, om_w,
                (self.r_w * force - self.drag(self.w_w + om_w)) / self.i_w]

    def simulate(self, duration, fs, rtol=1e-8):
        t_out = np.arange(0.0, duration, 1.0 / fs)
        y = np.array([0.0, self.dw, 0.0, 0.0])
        mode, t0 = 0, 0.0
        ts, ys, ms = [], [], []
        atol = np.array([1e-12, 1e-8, 1e-12, 1e-8])

        def boundary(level, direction):
            def ev(t, y, mode):
                return self.r_p * y[0] - self.r_w * y[2] - level
            ev.terminal, ev.direction = True, direction
            return ev

        events = {0: [boundary(self.b, 1), boundary(-self.b, -1)], 1: [boundary(self.b, -1)],
                  -1: [boundary(-self.b, 1)]}
        nxt = {0: [1, -1], 1: [0], -1: [0]}
        while t0 < duration:
            sel = t_out[(t_out >= t0)]
            sol = solve_ivp(self.rhs, (t0, duration), y, method="DOP853", rtol=rtol, atol=atol, args=(mode,),
                            events=events[mode], dense_output=True)
            t1 = sol.t[-1]
            sel = sel[sel <= t1]
            if sel.size:
                ts.append(sel)
                ys.append(sol.sol(sel))
                ms.append(np.full(sel.size, mode))
            hit = [i for i, te in enumerate(sol.t_events) if te.size]
            if sol.status != 1 or not hit:
                break
            i = hit[0]
            t0, y, new = sol.t_events[i][0], sol.y_events[i][0].copy(), nxt[mode][i]
            # put the state a hair on the new side of the boundary, so that a grazing re-crossing
            # within the first step is seen as a sign change
            level = self.b if (mode == 1 or new == 1) else -self.b
            side = new if new != 0 else -mode
            y[2] = (self.r_p * y[0] - (level + side * 1e-9 * self.b)) / self.r_w
            mode = new
            t_out = t_out[t_out > (sel[-1] if sel.size else -1.0)]
        t = np.concatenate(ts)
        Y = np.concatenate(ys, axis=1)
        M = np.concatenate(ms)
        acc = np.array([self.rhs(tt, yy, m) for tt, yy, m in zip(t, Y.T, M)])
        return {"t": t, "gears.mesh.dte": self.r_p * Y[0] - self.r_w * Y[2], "gears.wheel.accel": acc[:, 3],
                "gears.pinion.accel": acc[:, 1], "gears.pinion.speed": self.w_m + Y[1],
                "gears.wheel.speed": self.w_w + Y[3], "gears.mesh.contact": M.astype(float)}


def scipy_study(rig, parameter, factors, duration, settle, fs):
    specs = [rattle._scaled(rig, parameter, f) for f in factors]
    an = [rattle.analysis(s) for s in specs]
    models = [ScipyRig(s) for s in specs]
    start = time.perf_counter()
    rms = []
    for m, a in zip(models, an):
        out = m.simulate(duration, fs)
        st = rattle.impact_statistics(out["t"], out["gears.mesh.dte"], out["gears.wheel.accel"], a["half_backlash"],
                                      t_start=settle, min_flight=0.25 * 2 * math.pi / a["excitation_frequency"],
                                      max_window=2.0 * a["first_impact_duration"])
        rms.append((st.rms_first_impact, st.impact_class))
    elapsed = time.perf_counter() - start
    ref = rms[list(factors).index(1.0)][0]
    return elapsed, np.array([r[0] for r in rms]) / ref, [r[1] for r in rms], np.array([r[0] for r in rms])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--settle", type=float, default=0.5)
    ap.add_argument("--fs", type=float, default=500e3)
    ap.add_argument("--params", default="backlash,stiffness,inertia,damping")
    ap.add_argument("--scipy-only", action="store_true")
    args = ap.parse_args()
    rig = rattle.rattle_rig_spec()
    factors = list(rattle.STUDY_FACTORS)
    params = args.params.split(",")
    total_scipy = total_empt = 0.0
    for p in params:
        analytic = rattle.study(rig, p, factors, simulate=False).analytic
        t_s, sim_s, cls, raw = scipy_study(rig, p, factors, args.duration, args.settle, args.fs)
        total_scipy += t_s
        line = f"{p:9s} analytic {np.round(analytic, 3)}  scipy {np.round(sim_s, 3)} ({t_s:.1f} s) {cls}"
        if not args.scipy_only and rattle.has_simulator():
            start = time.perf_counter()
            res = rattle.study(rig, p, factors, simulate=True, duration=args.duration, settle=args.settle, fs=args.fs)
            t_e = time.perf_counter() - start
            total_empt += t_e
            line += f"  empt {np.round(res.simulated, 3)} ({t_e:.1f} s)"
        print(line, flush=True)
        print(f"{'':9s} scipy first-impact RMS (rad/s^2) {np.round(raw, 0)}", flush=True)
    n = len(params) * len(factors)
    print(f"{n} simulations of {args.duration} s at fs = {args.fs:g} Hz: scipy solve_ivp(DOP853, events) "
          f"{total_scipy:.1f} s" + (f", empt {total_empt:.1f} s" if total_empt else ", empt simulate not available"))


if __name__ == "__main__":
    main()
