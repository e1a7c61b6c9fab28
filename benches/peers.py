"""Peers harness (issue 6): empt against other integrators on the faulty testbed, 1 s at 50 kHz
output, each at several tolerances; a work-precision plot (mesh-force error over its ripple vs
wall time) and a table; growth of empt's wall time with model size and duration (fitted
exponent); empt's peak memory vs recorded channels and duration.

Peers (each on the equations of :mod:`benches.numpy_testbed`, built from the same description):
- numba fixed-step RK4 with every switch located (:mod:`benches.numba_testbed`);
- SUNDIALS CVODE (BDF and Adams) through scikit-sundae, numpy RHS, no event location;
- diffsol through pydiffsol, the model generated in DiffSL (rectangular waves as Heaviside of
  a cosine), tsit45 and bdf, no event location;
- diffrax Tsit5 (jax, jit-compiled; compile time excluded), no event location.
A peer that does not install, compile or run is reported as such in the table.

    python -m benches.peers                 # everything (about 10-20 min on 2 shared cores)
    python -m benches.peers --only peers    # just the work-precision part
    python -m benches.peers --only fast     # re-measure empt and numba side by side, keep the rest
    python -m benches.peers --only growth   # just growth and memory

Writes benches/results/peers.json, docs/figures/work_precision.png, docs/figures/growth.png.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from .common import CHANNELS, CURRENT, FORCE, FS, errors, machine, model, reference, run_empt, save, save_figure
from .numpy_testbed import NumpyTestbed, error_scales

FIG = Path(__file__).resolve().parent.parent / "docs" / "figures"


def _row(label, family, wall, duration, ef, es, **kw):
    r = {"solver": label, "family": family, "wall_s": wall, "rtf": duration / wall, "force_err": ef,
         "band_err": es, "duration": duration}
    r.update(kw)
    print(f"| {label} | {wall:.3f} | {duration / wall:.1f} | {ef:.2e} | {es:.2e} |", flush=True)
    return r


def _fail(label, family, why):
    print(f"| {label} | {why} | | | |", flush=True)
    return {"solver": label, "family": family, "skipped": why}


def _outputs(tb, t, Y, k=None):
    e = tb.element_names.index("stage2.ring_planet1")
    n = tb.n_free
    if k is None:
        k = np.array([tb.stiffness(tb.segments(tt, yy, nudge=False))[e] for tt, yy in zip(t, Y)])
    F = k * (Y[:, :n] @ tb.A[e]) + tb.C[e] * (Y[:, n:2 * n] @ tb.A[e])
    return F, tb.generator_currents(t, Y)[:, 0]


# ---------------------------------------------------------------- empt
def _interleaved(jobs, repeat):
    """Time every job `repeat` times, round-robin (one run of each job per round, the order
    rotated from round to round), and keep each job's minimum and its last result. A shared
    machine's slow spells then fall on every solver alike instead of on whichever happened to
    run during them."""
    best = [math.inf] * len(jobs)
    last = [None] * len(jobs)
    for rnd in range(repeat):
        # rotate the order each round: the first runs of a round were seen to be slower
        # (after the long galpha and numba runs), which biased whichever job came first
        for k in range(len(jobs)):
            i = (k + rnd * 5) % len(jobs)
            run = jobs[i][1]
            t0 = time.perf_counter()
            last[i] = run()
            best[i] = min(best[i], time.perf_counter() - t0)
    return best, last


def empt_jobs(m, duration):
    import empt

    jobs = []
    for rtol in [1e-2, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]:
        jobs.append(((f"empt dopri5 rtol {rtol:g}", "empt dopri5"),
                     lambda rtol=rtol: empt.simulate(m, duration, FS, method="dopri5", rtol=rtol, channels=CHANNELS, settle=0.0)))
    for rtol in [1e-2, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]:
        jobs.append(((f"empt tsit5 rtol {rtol:g}", "empt tsit5"),
                     lambda rtol=rtol: empt.simulate(m, duration, FS, method="tsit5", rtol=rtol, channels=CHANNELS, settle=0.0)))
    for rtol in [1e-3, 1e-6]:
        jobs.append(((f"empt exponential rtol {rtol:g}", "empt exponential"),
                     lambda rtol=rtol: empt.simulate(m, duration, FS, method="exponential", rtol=rtol,
                                                     channels=CHANNELS, settle=0.0)))
    for dt in [40e-6, 20e-6, 10e-6, 5e-6, 2.5e-6]:
        jobs.append(((f"empt galpha dt {dt * 1e6:g} us", "empt galpha"),
                     lambda dt=dt: empt.simulate(m, duration, FS, method="galpha", dt=dt, channels=CHANNELS, settle=0.0)))
    return jobs


def numba_jobs(tb, duration):
    """The numba jobs, or a failure row if numba does not install or compile."""
    try:
        from . import numba_testbed as nt
        nt.warm_up(tb)
    except Exception as exc:
        return [], [_fail("numba RK4 + located switches", "numba RK4", f"not available: {exc!r}")]
    return [((f"numba RK4 located, dt {20 / k:g} us", "numba RK4 located"),
             lambda k=k: nt.run(tb, duration, FS, steps_per_sample=k)) for k in [1, 2, 4, 8]], []


def fast_rows(m, tb, duration, ref, repeat):
    """empt (both methods) and numba, timed interleaved."""
    nj, failed = numba_jobs(tb, duration)
    jobs = empt_jobs(m, duration) + nj
    best, last = _interleaved(jobs, repeat)
    rows = []
    for ((label, family), _), wall, res in zip(jobs, best, last):
        if family.startswith("empt"):
            ef, es = errors(res[FORCE], res[CURRENT][:, 0], ref)
            steps = res.stats["steps"]
        else:
            t, Y, K, steps, events = res
            F, ia = _outputs(tb, t, Y, K)
            ef, es = errors(F, ia, ref)
        rows.append(_row(label, family, wall, duration, ef, es, steps=int(steps)))
    return rows + failed


# ---------------------------------------------------------------- SUNDIALS CVODE
def cvode_rows(tb, duration, ref, max_wall):
    try:
        from sksundae.cvode import CVODE
    except Exception as exc:
        return [_fail("CVODE (scikit-sundae)", "CVODE", f"not installed: {exc!r}")]
    rows = []
    t_eval = np.arange(int(duration * FS) + 1) / FS
    y0 = tb.initial_state()
    sc = error_scales(tb)
    for method, rtol in [("BDF", 1e-5), ("BDF", 1e-7), ("Adams", 1e-5), ("Adams", 1e-7)]:
        label = f"CVODE {method} rtol {rtol:g}"
        start = time.perf_counter()

        def f(t, y, yp):
            if time.perf_counter() - start > max_wall:
                raise RuntimeError(f"over {max_wall:g} s wall at t = {t:.4f} s")
            yp[:] = tb.rhs(t, y)

        try:
            solver = CVODE(f, method=method, rtol=rtol, atol=rtol * sc, max_num_steps=1_000_000, max_step=1e-4)
            t0 = time.perf_counter()
            sol = solver.solve(t_eval, y0)
            wall = time.perf_counter() - t0
            if not sol.success or len(sol.t) != len(t_eval):
                raise RuntimeError(f"{sol.message} (reached t = {sol.t[-1]:.4f})")
        except Exception as exc:
            rows.append(_fail(label, f"CVODE {method}", f"failed: {exc}"))
            continue
        F, ia = _outputs(tb, sol.t, np.asarray(sol.y))
        ef, es = errors(F, ia, ref)
        rows.append(_row(label, f"CVODE {method}", wall, duration, ef, es, nfev=int(getattr(sol, "nfev", -1) or -1)))
    return rows


# ---------------------------------------------------------------- diffsol (DiffSL)
def _num(x):
    s = format(float(x), ".17g")
    if s in ("inf", "-inf", "nan"):
        raise ValueError(s)
    return f"({s})" if s.startswith("-") else s


def diffsl_code(tb, y0):
    """The testbed's RHS in DiffSL: one scalar line per state; the rectangular mesh wave and the
    fault windows as `heaviside(cos(x - w/2) - cos(w/2))` (1 on the first `w` of each cycle)."""
    n = tb.n_free
    ns = tb.n_states
    lines = []
    lines.append("u_i {\n" + ",\n".join(f"  y{i} = {_num(y0[i])}" for i in range(ns)) + "\n}")
    w0 = tb.w0

    def lin(row, off):
        terms = [f"{_num(c)} * y{j + off}" for j, c in enumerate(row) if c != 0.0]
        return " + ".join(terms) if terms else "0"

    for s in np.nonzero(tb.sw_active)[0]:
        half = tb.sw_b1[s] / 2.0
        ang = f"{_num(tb.sw_rate[s] * w0)} * t + {_num(tb.sw_offset[s] - half)} + {lin(tb.S[s], 0)}"
        lines.append(f"g{s} {{ heaviside(cos({ang}) - {_num(math.cos(half))}) }}")
    for e in range(tb.A.shape[0]):
        sw = tb.el_switch[e]
        lo, hi = tb.levels[e, 1], tb.levels[e, 0]
        kexpr = _num(hi) if sw < 0 else f"{_num(lo)} + {_num(hi - lo)} * g{sw}"
        for j in np.nonzero(tb.fault_el == e)[0]:
            ds, dd = tb.fault_single[j], tb.fault_double[j]
            fs_ = tb.fault_sw[j]
            kexpr += f" - g{fs_} * ({_num(dd)} * g{sw} + {_num(ds)} * (1 - g{sw}))"
        lines.append(f"k{e} {{ {kexpr} }}")
        lines.append(f"f{e} {{ k{e} * ({lin(tb.A[e], 0)}) + {_num(tb.C[e])} * ({lin(tb.A[e], n)}) }}")
    mo, ge = tb.motor, tb.gen
    s, d = mo["state"], mo["dof"]
    P = {k: _num(v) for k, v in mo.items() if isinstance(v, float)}
    lines += [
        f"mid {{ (y{s} - {P['flux']}) / {P['ld']} }}", f"miq {{ y{s + 1} / {P['lq']} }}",
        f"mwm {{ {_num(tb.kappa[d] * w0)} + y{n + d} }}", f"mwr {{ {P['p']} * mwm }}",
        f"mew {{ {_num(w0)} - mwm }}", f"meq {{ {P['kp_w']} * mew + y{s + 2} - miq }}",
        f"mvd0 {{ {P['kp_d']} * (0 - mid) + y{s + 3} - mwr * {P['lq']} * miq }}",
        f"mvq0 {{ {P['kp_q']} * meq + y{s + 4} + mwr * ({P['ld']} * mid + {P['flux']}) }}",
        f"msc {{ min(1, {P['v_max']} / sqrt(mvd0 * mvd0 + mvq0 * mvq0 + 1e-30)) }}",
        f"mte {{ 1.5 * {P['p']} * ({P['flux']} * miq + ({_num(mo['ld'] - mo['lq'])}) * mid * miq) }}",
    ]
    s2, d2 = ge["state"], ge["dof"]
    G = {k: _num(v) for k, v in ge.items() if isinstance(v, float)}
    lines += [
        f"gid {{ (y{s2} - {G['flux']}) / {G['ld']} }}", f"giq {{ y{s2 + 1} / {G['lq']} }}",
        f"gwr {{ {G['p']} * ({_num(tb.kappa[d2] * w0)} + y{n + d2}) }}",
        f"gte {{ 1.5 * {G['p']} * ({G['flux']} * giq + ({_num(ge['ld'] - ge['lq'])}) * gid * giq) }}",
    ]
    F = []
    for i in range(n):
        F.append(f"y{n + i}")
    for i in range(n):
        terms = [f"{_num(-tb.A[e, i])} * f{e}" for e in range(tb.A.shape[0]) if tb.A[e, i] != 0.0]
        if i == d:
            terms.append("mte")
        if i == d2:
            terms.append("gte")
        F.append(f"({' + '.join(terms)}) / {_num(tb.J[i])}")
    F += [
        f"msc * mvd0 - {P['rs']} * (y{s} - {P['flux']}) / {P['ld']} + mwr * y{s + 1}",
        f"msc * mvq0 - {P['rs']} * y{s + 1} / {P['lq']} - mwr * y{s}",
        f"{P['ki_w']} * mew", f"{P['ki_d']} * (0 - mid)", f"{P['ki_q']} * meq",
        f"(0 - {G['R']}) * gid - {G['rs']} * (y{s2} - {G['flux']}) / {G['ld']} + gwr * y{s2 + 1}",
        f"(0 - {G['R']}) * giq - {G['rs']} * y{s2 + 1} / {G['lq']} - gwr * y{s2}",
    ]
    lines.append("F_i {\n" + ",\n".join(f"  {x}" for x in F) + "\n}")
    lines.append("out_i {\n" + ",\n".join(f"  y{i}" for i in range(ns)) + "\n}")
    return "\n".join(lines)


def diffsol_rows(tb, duration, ref, max_wall):
    try:
        import pydiffsol as ds
    except Exception as exc:
        return [_fail("diffsol (pydiffsol)", "diffsol", f"not installed: {exc!r}")]
    rows = []
    y0 = tb.initial_state()
    code = diffsl_code(tb, y0)
    t_eval = np.arange(int(duration * FS) + 1) / FS
    try:
        t0 = time.perf_counter()
        ode = ds.Ode(code, matrix_type=ds.nalgebra_dense)
        compile_s = time.perf_counter() - t0
        print(f"  (DiffSL JIT compile {compile_s:.1f} s)", flush=True)
    except Exception as exc:
        return [_fail("diffsol (pydiffsol)", "diffsol", f"DiffSL compile failed: {exc}")]
    # a 1 ms probe first: a solver that takes longer than max_wall/1000 there is not run for 1 s
    for solver, rtol in [("tsit45", 1e-5), ("tsit45", 1e-7), ("bdf", 1e-5), ("esdirk34", 1e-5)]:
        label = f"diffsol {solver} rtol {rtol:g}"
        try:
            ode.ode_solver = getattr(ds, solver)
            ode.rtol, ode.atol = rtol, rtol * 1e-5
            t0 = time.perf_counter()
            probe = ode.solve_dense(np.array([]), t_eval[:501])
            probe_s = time.perf_counter() - t0
            if probe_s * len(t_eval) / 501 > max_wall:
                rows.append(_fail(label, f"diffsol {solver}",
                                  f"skipped: 10 ms took {probe_s:.1f} s (> {max_wall:g} s projected for 1 s)"))
                continue
            t0 = time.perf_counter()
            sol = ode.solve_dense(np.array([]), t_eval)
            wall = time.perf_counter() - t0
        except Exception as exc:
            rows.append(_fail(label, f"diffsol {solver}", f"failed: {str(exc)[:200]}"))
            continue
        Y = np.asarray(sol.ys).T
        F, ia = _outputs(tb, t_eval, Y)
        ef, es = errors(F, ia, ref)
        rows.append(_row(label, f"diffsol {solver}", wall, duration, ef, es))
    return rows


# ---------------------------------------------------------------- diffrax
def diffrax_rows(tb, duration, ref, max_wall):
    try:
        import jax
        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp
        import diffrax
    except Exception as exc:
        return [_fail("diffrax Tsit5", "diffrax", f"not installed: {exc!r}")]
    n = tb.n_free
    A, C, J = jnp.asarray(tb.A), jnp.asarray(tb.C), jnp.asarray(tb.J)
    S, off, rate, b1 = jnp.asarray(tb.S), jnp.asarray(tb.sw_offset), jnp.asarray(tb.sw_rate), jnp.asarray(tb.sw_b1)
    lev, els = jnp.asarray(tb.levels), jnp.asarray(np.maximum(tb.el_switch, 0))
    has_sw = jnp.asarray(tb.el_switch >= 0)
    fmat = jnp.asarray(tb._fault_mat)
    fsw, fdd, fds = jnp.asarray(tb.fault_sw), jnp.asarray(tb.fault_double), jnp.asarray(tb.fault_single)
    fel, mk = jnp.asarray(tb.fault_el), jnp.asarray(tb.mean_k)
    mo, ge = tb.motor, tb.gen
    w0 = tb.w0

    def vf(t, y, args):
        q, u = y[:n], y[n:2 * n]
        x = jnp.mod(rate * w0 * t + off + S @ q, 2 * jnp.pi)
        seg = (x >= b1).astype(jnp.int32)
        k = jnp.where(has_sw, lev[jnp.arange(lev.shape[0]), seg[els]], lev[:, 0])
        base = k[fel]
        drop = jnp.where(seg[fsw] == 0, jnp.where(base > mk[fel], fdd, fds), 0.0)
        k = jnp.maximum(k - fmat @ drop, 0.0)
        force = -(A.T @ (k * (A @ q) + C * (A @ u)))
        s, d = mo["state"], mo["dof"]
        i_d, i_q = (y[s] - mo["flux"]) / mo["ld"], y[s + 1] / mo["lq"]
        wm = tb.kappa[d] * w0 + u[d]
        wr = mo["p"] * wm
        e_w = w0 - wm
        e_q = mo["kp_w"] * e_w + y[s + 2] - i_q
        v_d = mo["kp_d"] * (-i_d) + y[s + 3] - wr * mo["lq"] * i_q
        v_q = mo["kp_q"] * e_q + y[s + 4] + wr * (mo["ld"] * i_d + mo["flux"])
        sc = jnp.minimum(1.0, mo["v_max"] / jnp.sqrt(v_d * v_d + v_q * v_q + 1e-30))
        v_d, v_q = v_d * sc, v_q * sc
        mdot = jnp.stack([v_d - mo["rs"] * (y[s] - mo["flux"]) / mo["ld"] + wr * y[s + 1],
                          v_q - mo["rs"] * y[s + 1] / mo["lq"] - wr * y[s],
                          mo["ki_w"] * e_w, mo["ki_d"] * (-i_d), mo["ki_q"] * e_q])
        force = force.at[d].add(1.5 * mo["p"] * (mo["flux"] * i_q + (mo["ld"] - mo["lq"]) * i_d * i_q))
        s2, d2 = ge["state"], ge["dof"]
        gi_d, gi_q = (y[s2] - ge["flux"]) / ge["ld"], y[s2 + 1] / ge["lq"]
        gwr = ge["p"] * (tb.kappa[d2] * w0 + u[d2])
        gdot = jnp.stack([-ge["R"] * gi_d - ge["rs"] * (y[s2] - ge["flux"]) / ge["ld"] + gwr * y[s2 + 1],
                          -ge["R"] * gi_q - ge["rs"] * y[s2 + 1] / ge["lq"] - gwr * y[s2]])
        force = force.at[d2].add(1.5 * ge["p"] * (ge["flux"] * gi_q + (ge["ld"] - ge["lq"]) * gi_d * gi_q))
        return jnp.concatenate([u, force / J, mdot, gdot])

    t_eval = np.arange(int(duration * FS) + 1) / FS
    y0 = jnp.asarray(tb.initial_state())
    sc = jnp.asarray(error_scales(tb))
    rows = []
    for rtol in [1e-5, 1e-7]:
        label = f"diffrax Tsit5 rtol {rtol:g}"

        @jax.jit
        def solve(y0, rtol=rtol):
            return diffrax.diffeqsolve(diffrax.ODETerm(vf), diffrax.Tsit5(), t0=0.0, t1=float(t_eval[-1]), dt0=1e-6,
                                       y0=y0, saveat=diffrax.SaveAt(ts=jnp.asarray(t_eval)),
                                       stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * sc),
                                       max_steps=4_000_000).ys
        try:
            t0 = time.perf_counter()
            solve(y0).block_until_ready()
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            Y = np.asarray(solve(y0).block_until_ready())
            wall = time.perf_counter() - t0
        except Exception as exc:
            rows.append(_fail(label, "diffrax Tsit5", f"failed: {str(exc)[:200]}"))
            continue
        F, ia = _outputs(tb, t_eval, Y)
        ef, es = errors(F, ia, ref)
        rows.append(_row(label, "diffrax Tsit5", wall, duration, ef, es, first_call_s=first))
    return rows


# ---------------------------------------------------------------- plot
def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    fams = []
    for r in rows:
        if "force_err" in r and r["family"] not in fams:
            fams.append(r["family"])
    for f in fams:
        rr = sorted([r for r in rows if r.get("family") == f and "force_err" in r], key=lambda r: r["wall_s"])
        style = "o-" if f.startswith("empt") else "s--"
        ax.loglog([r["wall_s"] for r in rr], [max(r["force_err"], 1e-12) for r in rr], style, label=f, lw=2 if f.startswith("empt") else 1)
    ax.axhline(1e-3, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("wall time for 1 s simulated at 50 kHz output (s)")
    ax.set_ylabel("stage-2 ring-mesh force RMS error / RMS ripple")
    ax.set_title("Faulty testbed, condition I: work-precision\n" + machine()[:90], fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    save_figure(fig, path)


# ---------------------------------------------------------------- growth and memory
def chain_model(pairs: int):
    """The faulty testbed with its back-to-back pair of planetary stages repeated `pairs` times:
    motor - coupling 1 - [stage | carriers joined | stage] - coupling - [...] - coupling 2 -
    generator, so 2 x `pairs` stages at the testbed's speeds and loads (each pair has ratio 1).
    Only the testbed's own crack (stage 2) is kept."""
    import copy

    import empt

    comps = {c["name"]: c for c in model().spec["components"]}
    healthy = copy.deepcopy(comps["stage1"])
    out = [copy.deepcopy(comps["motor"]), copy.deepcopy(comps["coupling1"])]
    for k in range(pairs):
        a, b = f"stage{2 * k + 1}", f"stage{2 * k + 2}"
        sa = dict(copy.deepcopy(healthy), name=a)
        sb = dict(copy.deepcopy(comps["stage2"] if k == 0 else healthy), name=b)
        out += [sa, {"type": "rigid", "name": f"spline{k + 1}", "between": [f"{a}.carrier", f"{b}.carrier"]}, sb]
        if k + 1 < pairs:
            out.append(dict(copy.deepcopy(comps["coupling2"]), name=f"shaft{k + 1}",
                            between=[f"{b}.sun", f"stage{2 * k + 3}.sun"]))
    out[1]["between"] = ["motor", "stage1.sun"]
    out.append(dict(copy.deepcopy(comps["coupling2"]), between=[f"stage{2 * pairs}.sun", "generator"]))
    out.append(copy.deepcopy(comps["generator"]))
    return empt.Model({"name": f"chain-{2 * pairs}-stages", "components": out})


def _fit(x, y):
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def growth(repeat):
    out = {"planets": [], "stages": [], "duration": []}
    base = model()
    for p in [3, 4, 5, 6, 7, 8]:
        m = base.with_overrides(**{"stage1.planets": p, "stage2.planets": p})
        wall, res = run_empt(m, 0.5, "dopri5", rtol=1e-6, repeat=repeat)
        out["planets"].append({"planets": p, "dofs": len(m.summary()["dofs"]), "wall_s": wall, "steps": res.stats["steps"],
                               "events": res.stats["events"]})
        print(f"  planets {p}: {wall:.3f} s for 0.5 s, steps {res.stats['steps']}, events {res.stats['events']}", flush=True)
    for pairs in [1, 2, 4, 8]:
        m = chain_model(pairs)
        wall, res = run_empt(m, 0.5, "dopri5", rtol=1e-6, repeat=repeat)
        dofs = len(m.summary()["dofs"])
        out["stages"].append({"stages": 2 * pairs, "dofs": dofs, "wall_s": wall, "steps": res.stats["steps"],
                              "events": res.stats["events"], "us_per_step": 1e6 * wall / res.stats["steps"]})
        print(f"  stages {2 * pairs} ({dofs} DOFs): {wall:.3f} s for 0.5 s, steps {res.stats['steps']}, "
              f"events {res.stats['events']}, {1e6 * wall / res.stats['steps']:.2f} us per step", flush=True)
    for d in [1, 2, 5, 10, 30, 60]:
        wall, res = run_empt(base, float(d), "dopri5", rtol=1e-6, repeat=1 if d > 5 else repeat)
        out["duration"].append({"duration": d, "wall_s": wall, "steps": res.stats["steps"]})
        print(f"  duration {d} s: {wall:.3f} s", flush=True)
    out["planets_exponent"] = _fit([r["planets"] for r in out["planets"]], [r["wall_s"] for r in out["planets"]])
    st = out["stages"]
    out["dofs_exponent"] = _fit([r["dofs"] for r in st], [r["wall_s"] for r in st])
    out["dofs_exponent_per_step"] = _fit([r["dofs"] for r in st], [r["us_per_step"] for r in st])
    out["duration_exponent"] = _fit([r["duration"] for r in out["duration"]], [r["wall_s"] for r in out["duration"]])
    print(f"  fitted exponents: planets {out['planets_exponent']:.2f}, DOFs (chains) {out['dofs_exponent']:.2f} "
          f"(per step {out['dofs_exponent_per_step']:.2f}), duration {out['duration_exponent']:.2f}", flush=True)
    return out


_MEM_SNIPPET = """
import resource, sys, json, empt
from benches.common import model
chs = json.loads(sys.argv[1]); d = float(sys.argv[2])
m = model()
def rss_kb():  # current resident set (the peak so far would hide what the run adds)
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) for l in fh if l.startswith("VmRSS:"))
base = rss_kb()
res = empt.simulate(m, d, 50000.0, method="dopri5", rtol=1e-6, channels=chs)
# VmHWM, not ru_maxrss: ru_maxrss survives exec and would report the parent's size at fork
with open("/proc/self/status") as fh:
    peak = next(int(l.split()[1]) for l in fh if l.startswith("VmHWM:"))
n = sum(v.size for k, v in res.data.items()) if hasattr(res, "data") else 0
print(json.dumps({"rss_before_kb": base, "rss_peak_kb": peak, "values": int(n)}))
"""


def memory():
    import empt

    all_ch = empt.testbed("I").summary()["channels"]
    sets = {"2 channels": CHANNELS, "default set": None, f"all {len(all_ch)} channels": all_ch}
    out = []
    root = Path(__file__).resolve().parent.parent
    for name, chs in sets.items():
        for d in [1.0, 4.0, 16.0]:
            r = subprocess.run([sys.executable, "-c", _MEM_SNIPPET, json.dumps(chs), str(d)], capture_output=True,
                               text=True, cwd=root)
            if r.returncode:
                out.append({"channels": name, "duration": d, "error": r.stderr[-300:]})
                continue
            v = json.loads(r.stdout.strip().splitlines()[-1])
            v.update(channels=name, duration=d, increase_mb=(v["rss_peak_kb"] - v["rss_before_kb"]) / 1024)
            out.append(v)
            print(f"  memory {name}, {d:g} s: peak RSS +{v['increase_mb']:.0f} MB over the RSS before the run ({v['values']} values, "
                  f"{v['values'] * 8 / 2**20:.0f} MB of samples)", flush=True)
    return out


def plot_growth(g, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, c, b) = plt.subplots(1, 3, figsize=(12, 3.6))
    a.loglog([r["planets"] for r in g["planets"]], [r["wall_s"] for r in g["planets"]], "o-")
    a.set_xlabel("planets per stage (testbed, 2 stages)")
    a.set_ylabel("wall (s) for 0.5 s simulated")
    a.set_title(f"planets: exponent {g['planets_exponent']:.2f}", fontsize=9)
    st = g.get("stages", [])
    if st:
        c.loglog([r["dofs"] for r in st], [r["wall_s"] for r in st], "o-", label="wall")
        c.loglog([r["dofs"] for r in st], [r["us_per_step"] * 1e-6 * st[0]["steps"] for r in st], "s--",
                 label="cost per step x steps of the shortest chain")
        for r in st:
            c.annotate(f"{r['stages']} stages", (r["dofs"], r["wall_s"]), fontsize=7)
        c.set_xlabel("DOFs (chains of 2..16 planetary stages)")
        c.set_ylabel("wall (s) for 0.5 s simulated")
        c.set_title(f"chains: exponent {g['dofs_exponent']:.2f} (per step {g['dofs_exponent_per_step']:.2f})", fontsize=9)
        c.legend(fontsize=7)
    b.loglog([r["duration"] for r in g["duration"]], [r["wall_s"] for r in g["duration"]], "o-")
    b.set_xlabel("simulated duration (s)")
    b.set_ylabel("wall (s)")
    b.set_title(f"duration: exponent {g['duration_exponent']:.2f}", fontsize=9)
    for ax in (a, b, c):
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("empt dopri5 rtol 1e-6, 50 kHz output: " + machine()[:70], fontsize=8)
    save_figure(fig, path)


# ---------------------------------------------------------------- summary and tables
def wall_at(rows, family, target=1e-3):
    """Wall time of `family` at mesh-force error `target`, read off its work-precision front
    (the runs no more-accurate run beats on time): log-log interpolation between the two front
    runs that bracket the target; if every front run is more accurate than the target, the
    cheapest of them, an upper bound; if none is, no value. Returns (wall or None, whether
    the wall is an upper bound)."""
    pts = sorted({(r["force_err"], r["wall_s"]) for r in rows if r.get("family") == family and "force_err" in r})
    front = []
    for e, w in pts:  # ascending error: keep a run only if it is cheaper than every more accurate one
        if not front or w < front[-1][1]:
            front.append((e, w))
    lo = [p for p in front if p[0] <= target]
    hi = [p for p in front if p[0] > target]
    if lo and hi:
        (e0, w0), (e1, w1) = lo[-1], hi[0]
        return w0 * (target / e0) ** (math.log(w1 / w0) / math.log(e1 / e0)), False
    if lo:
        return lo[-1][1], True
    return None, False


def summary(rows, targets=(1e-3, 1e-5)):
    fams = []
    for r in rows:
        if "force_err" in r and r["family"] not in fams:
            fams.append(r["family"])
    out = []
    for f in fams:
        entry = {"family": f}
        for tg in targets:
            w, bound = wall_at(rows, f, tg)
            entry[f"{tg:g}"] = {"wall_s": w, "upper_bound": bound}
        out.append(entry)
    for tg in targets:
        key = f"{tg:g}"
        peers = [e for e in out if not e["family"].startswith("empt") and e[key]["wall_s"]]
        if not peers:
            continue
        best = min(peers, key=lambda e: e[key]["wall_s"])
        for emp in out:
            if emp["family"].startswith("empt") and emp[key]["wall_s"]:
                emp[key]["best_peer"] = best["family"]
                emp[key]["speedup"] = best[key]["wall_s"] / emp[key]["wall_s"]
    return out


def _table(summ, rows):
    lines = ["| solver | wall at error 1e-3 (s) | wall at error 1e-5 (s) | cheapest run: wall (s), error |",
             "|---|---|---|---|"]
    for e in summ:
        cells = []
        for key in ("0.001", "1e-05"):
            w = e[key]["wall_s"]
            cells.append("not reached" if w is None else ("<= " if e[key]["upper_bound"] else "") + f"{w:.3f}")
        fr = [r for r in rows if r.get("family") == e["family"] and "force_err" in r]
        c = min(fr, key=lambda r: r["wall_s"])
        lines.append(f"| {e['family']} | {cells[0]} | {cells[1]} | {c['wall_s']:.3f}, {c['force_err']:.1e} |")
    for r in rows:
        if "skipped" in r:
            lines.append(f"| {r['solver']} | {r['skipped']} | | |")
    notes = []
    for key, name in (("0.001", "1e-3"), ("1e-05", "1e-5")):
        for emp in summ:
            if emp["family"].startswith("empt") and "speedup" in emp[key]:
                notes.append(f"at error {name} {emp['family']} is {emp[key]['speedup']:.2f}x faster than the best "
                             f"peer ({emp[key]['best_peer']})")
    notes_head = ("Wall at an error is read off each solver's work-precision front: log-log interpolation "
                  "between the two runs that bracket it, or, marked <=, the cheapest run at least that "
                  "accurate (an upper bound; numba's coarsest step is the 20 us output period)")
    notes.insert(0, notes_head)
    tail = "; ".join(notes[1:])
    return "\n".join(lines) + "\n\n" + notes[0] + ".\n\n" + tail[:1].upper() + tail[1:] + "."


def write_tables(payload, paths=None):
    """Rewrite the generated blocks (between `<!-- peers:begin -->` and `<!-- peers:end -->`) of
    README.md and docs/benchmarks.md from a peers payload."""
    root = Path(__file__).resolve().parent.parent
    rows = payload.get("rows")
    if not rows:
        return
    summ = summary(rows)
    payload["summary"] = summ
    head = (f"Measured by `python -m benches.peers` on {payload.get('machine', machine())}; "
            f"minimum of {payload.get('repeat', '?')} runs; faulty testbed, 1 s at 50 kHz output; error = "
            "stage-2 ring-mesh force RMS error over its RMS ripple against empt at rtol 1e-11.")
    if payload.get("fast_only"):
        head += (" empt and numba were re-measured side by side (interleaved, one run) by "
                 "`python -m benches.peers --only fast`; the slower peers' rows are those of the last "
                 "full run.")
    block = head + "\n\n" + _table(summ, rows)
    full = ["| solver | wall (s) | x real time | mesh-force error / ripple | 400-500 Hz current error |", "|---|---|---|---|---|"]
    for r in rows:
        if "force_err" in r:
            full.append(f"| {r['solver']} | {r['wall_s']:.3f} | {r['rtf']:.1f} | {r['force_err']:.2e} | {r['band_err']:.2e} |")
        else:
            full.append(f"| {r['solver']} | {r.get('skipped', '')} | | | |")
    blocks = {(root / "README.md", "peers"): block,
              (root / "docs" / "benchmarks.md", "peers"): block + "\n\nEvery run:\n\n" + "\n".join(full)}
    if payload.get("growth"):
        blocks[(root / "docs" / "benchmarks.md", "growth")] = _growth_table(payload["growth"])
    if payload.get("memory"):
        blocks[(root / "docs" / "benchmarks.md", "memory")] = _memory_table(payload["memory"])
    for (path, tag), text in (paths or blocks).items():
        src = path.read_text()
        b, e = f"<!-- {tag}:begin -->", f"<!-- {tag}:end -->"
        if b not in src or e not in src:
            print(f"  {path.name}: no {b} block, not updated", flush=True)
            continue
        pre, rest = src.split(b, 1)
        _, post = rest.split(e, 1)
        path.write_text(pre + b + "\n" + text + "\n" + e + post)
        print(f"  wrote the {tag} block into {path.relative_to(root)}", flush=True)


def _growth_table(g):
    lines = ["| model | DOFs | wall (s) for 0.5 s | steps | events | us per step |", "|---|---|---|---|---|---|"]
    for r in g.get("stages", []):
        lines.append(f"| {r['stages']} stages | {r['dofs']} | {r['wall_s']:.3f} | {r['steps']} | {r['events']} | {r['us_per_step']:.2f} |")
    for r in g["planets"]:
        lines.append(f"| testbed, {r['planets']} planets per stage | {r.get('dofs', '')} | {r['wall_s']:.3f} | {r['steps']} | {r['events']} | "
                     f"{1e6 * r['wall_s'] / r['steps']:.2f} |")
    lines.append("")
    lines.append("| duration (s) | " + " | ".join(f"{r['duration']:g}" for r in g["duration"]) + " |")
    lines.append("|---|" + "---|" * len(g["duration"]))
    lines.append("| wall (s) | " + " | ".join(f"{r['wall_s']:.2f}" for r in g["duration"]) + " |")
    lines.append("")
    ex = [f"planets {g['planets_exponent']:.2f}"]
    if "dofs_exponent" in g:
        ex.append(f"DOFs over the chains {g['dofs_exponent']:.2f} (cost per step {g['dofs_exponent_per_step']:.2f})")
    ex.append(f"duration {g['duration_exponent']:.2f}")
    d = g["duration"]
    if all("steps" in r for r in d):
        ex.append(f"steps against duration {_fit([r['duration'] for r in d], [r['steps'] for r in d]):.2f} "
                  f"(wall per step {min(1e6 * r['wall_s'] / r['steps'] for r in d):.2f}-"
                  f"{max(1e6 * r['wall_s'] / r['steps'] for r in d):.2f} us)")
    lines.append("Fitted exponents (log-log least squares): " + ", ".join(ex) + ".")
    return "\n".join(lines)


def _memory_table(mem):
    durs = sorted({r["duration"] for r in mem})
    names = list(dict.fromkeys(r["channels"] for r in mem))
    lines = ["| recorded | " + " | ".join(f"{d:g} s" for d in durs) + " |", "|---|" + "---|" * len(durs)]
    for nm in names:
        cells = []
        for d in durs:
            r = next((x for x in mem if x["channels"] == nm and x["duration"] == d), None)
            if r is None or "error" in r:
                cells.append("failed")
            else:
                cells.append(f"+{r['increase_mb']:.0f} MB ({r['values'] * 8 / 2**20:.0f} MB of samples)")
        lines.append(f"| {nm} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-wall", type=float, default=60.0)
    ap.add_argument("--only", choices=["peers", "fast", "growth", "memory"], default=None,
                    help="fast: re-measure empt and numba side by side (interleaved) and replace their "
                         "rows in benches/results/peers.json, keeping the slower peers' rows of the last "
                         "full run")
    ap.add_argument("--tables", action="store_true",
                    help="only rewrite the README and docs/benchmarks.md blocks from benches/results/peers.json")
    a = ap.parse_args(argv)
    results = Path(__file__).resolve().parent / "results"
    if a.tables:
        payload = json.loads((results / "peers.json").read_text())
        write_tables(payload)
        return 0
    if a.only == "memory":
        path = results / "peers.json"
        payload = json.loads(path.read_text()) if path.exists() else {}
        payload["memory"] = memory()
        path.write_text(json.dumps(payload, indent=1, default=float))
        return 0
    if a.only == "fast":
        path = results / "peers.json"
        payload = json.loads(path.read_text()) if path.exists() else {}
        m = model()
        tb = NumpyTestbed(m.spec)
        ref = reference(a.duration)
        print(f"machine: {machine()}", flush=True)
        fast = fast_rows(m, tb, a.duration, ref, a.repeat)
        fams = {r["family"] for r in fast}
        kept = [r for r in payload.get("rows", []) if r.get("family") not in fams
                and not r.get("family", "").startswith("empt")]
        payload["rows"] = fast + kept
        payload["repeat"] = a.repeat
        payload["machine"] = machine()
        payload["fast_only"] = True
        plot(payload["rows"], FIG / "work_precision.png")
        write_tables(payload)
        path.write_text(json.dumps(payload, indent=1, default=float))
        return 0
    print(f"machine: {machine()}", flush=True)
    payload = {"duration": a.duration}
    results = Path(__file__).resolve().parent / "results"
    if a.only in (None, "peers"):
        m = model()
        tb = NumpyTestbed(m.spec)
        ref = reference(a.duration)
        print("| solver | wall (s) | x real time | mesh-force error / ripple | 400-500 Hz current error |")
        print("|---|---|---|---|---|", flush=True)
        # empt and numba (the two fastest) are timed interleaved, run by run, so a slow spell of
        # a shared machine does not favour either
        rows = fast_rows(m, tb, a.duration, ref, a.repeat)
        rows += diffsol_rows(tb, a.duration, ref, a.max_wall)
        rows += diffrax_rows(tb, a.duration, ref, a.max_wall)
        rows += cvode_rows(tb, a.duration, ref, a.max_wall)
        scipy_json = results / "bench_testbed.json"
        if scipy_json.exists():  # the scipy rows of `python -m benches.bench_testbed`, for the plot
            rows += [r for r in json.loads(scipy_json.read_text())["rows"] if r["solver"].startswith("scipy")]
        payload["rows"] = rows
        payload["repeat"] = a.repeat
        payload["machine"] = machine()
        plot(rows, FIG / "work_precision.png")
        write_tables(payload)
    if a.only in (None, "growth"):
        g = growth(a.repeat)
        payload["growth"] = g
        payload["memory"] = memory()
        plot_growth(g, FIG / "growth.png")
        if a.only is None:  # the growth and memory blocks too (the peers block is written above)
            write_tables(payload)
    save("peers" if a.only is None else f"peers_{a.only}", payload)


if __name__ == "__main__":
    sys.exit(main())
