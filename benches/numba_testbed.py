"""The strongest hand-written baseline: numba fixed-step RK4 on the testbed equations of
:mod:`benches.numpy_testbed`, with every mesh-stiffness switch and fault-window edge located
(the step is cut at the predicted crossing, stiffness held constant inside each sub-step), as the
throw-away prototype of the testbed did (docs/model.md, numerics).

``run(tb, duration, fs, steps_per_sample)`` returns ``(t, y, k_elem)``: the state and the element
stiffnesses at every output sample. Compile once with :func:`warm_up` before timing.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .numpy_testbed import ANGLE_TOL, EVENT_GROUP_TIME, NumpyTestbed

TWO_PI = 2.0 * math.pi


def pack(tb: NumpyTestbed):
    """The model as flat arrays for the compiled kernels."""
    ne = tb.A.shape[0]
    rows_i = np.zeros((ne, 3), np.int64)
    rows_c = np.zeros((ne, 3))
    rows_n = np.zeros(ne, np.int64)
    for e in range(ne):
        nz = np.nonzero(tb.A[e])[0]
        rows_n[e] = len(nz)
        rows_i[e, :len(nz)] = nz
        rows_c[e, :len(nz)] = tb.A[e, nz]
    act = np.nonzero(tb.sw_active)[0]
    ns = tb.S.shape[0]
    sw_i = np.zeros((ns, 2), np.int64)
    sw_c = np.zeros((ns, 2))
    sw_n = np.zeros(ns, np.int64)
    for s in range(ns):
        nz = np.nonzero(tb.S[s])[0]
        sw_n[s] = len(nz)
        sw_i[s, :len(nz)] = nz
        sw_c[s, :len(nz)] = tb.S[s, nz]
    mo, ge = tb.motor, tb.gen
    mot = np.array([mo["dof"], mo["state"], mo["p"], mo["rs"], mo["ld"], mo["lq"], mo["flux"], mo["kp_w"],
                    mo["ki_w"], mo["kp_d"], mo["ki_d"], mo["kp_q"], mo["ki_q"], mo["v_max"],
                    tb.kappa[mo["dof"]]], float)
    gen = np.array([ge["dof"], ge["state"], ge["p"], ge["rs"], ge["ld"], ge["lq"], ge["flux"], ge["R"],
                    tb.kappa[ge["dof"]]], float)
    fe = tb.fault_el.astype(np.int64)
    fs_ = tb.fault_sw.astype(np.int64)
    return (tb.n_free, tb.J.copy(), rows_i, rows_c, rows_n, tb.C.copy(), tb.levels.copy(),
            tb.el_switch.astype(np.int64), tb.mean_k.copy(), fe, fs_, tb.fault_single.astype(float),
            tb.fault_double.astype(float), act.astype(np.int64), sw_i, sw_c, sw_n, tb.sw_offset.copy(),
            tb.sw_rate.copy(), tb.sw_b1.copy(), mot, gen, tb.w0)


@njit(cache=True, fastmath=False)
def _stiffness(seg, levels, el_switch, mean_k, fe, fsw, fsingle, fdouble, k):
    for e in range(levels.shape[0]):
        s = el_switch[e]
        k[e] = levels[e, 0] if s < 0 else levels[e, seg[s]]
    for j in range(fe.shape[0]):
        e = fe[j]
        if seg[fsw[j]] == 0:
            base = levels[e, seg[el_switch[e]]] if el_switch[e] >= 0 else levels[e, 0]
            k[e] -= fdouble[j] if base > mean_k[e] else fsingle[j]
    for e in range(levels.shape[0]):
        if k[e] < 0.0:
            k[e] = 0.0


@njit(cache=True, fastmath=False)
def _rhs(t, y, k, out, n, J, rows_i, rows_c, rows_n, C, mot, gen, w0, force):
    for i in range(n):
        force[i] = 0.0
    for e in range(rows_n.shape[0]):
        d = 0.0
        v = 0.0
        for j in range(rows_n[e]):
            d += rows_c[e, j] * y[rows_i[e, j]]
            v += rows_c[e, j] * y[n + rows_i[e, j]]
        f = k[e] * d + C[e] * v
        for j in range(rows_n[e]):
            force[rows_i[e, j]] -= rows_c[e, j] * f
    # motor, vector control
    dof = int(mot[0]); s = int(mot[1]); p = mot[2]; rs = mot[3]; ld = mot[4]; lq = mot[5]; fl = mot[6]
    ld_ = y[s]; lq_ = y[s + 1]; xw = y[s + 2]; xd = y[s + 3]; xq = y[s + 4]
    i_d = (ld_ - fl) / ld
    i_q = lq_ / lq
    wm = mot[14] * w0 + y[n + dof]
    wr = p * wm
    e_w = w0 - wm
    e_d = -i_d
    e_q = mot[7] * e_w + xw - i_q
    v_d = mot[9] * e_d + xd - wr * lq * i_q
    v_q = mot[11] * e_q + xq + wr * (ld * i_d + fl)
    mag = math.sqrt(v_d * v_d + v_q * v_q)
    if mag > mot[13]:
        v_d *= mot[13] / mag
        v_q *= mot[13] / mag
    out[s] = v_d - rs * (ld_ - fl) / ld + wr * lq_
    out[s + 1] = v_q - rs * lq_ / lq - wr * ld_
    out[s + 2] = mot[8] * e_w
    out[s + 3] = mot[10] * e_d
    out[s + 4] = mot[12] * e_q
    force[dof] += 1.5 * p * (fl * i_q + (ld - lq) * i_d * i_q)
    # generator into the resistor
    dof = int(gen[0]); s = int(gen[1]); p = gen[2]; rs = gen[3]; ld = gen[4]; lq = gen[5]; fl = gen[6]
    ld_ = y[s]; lq_ = y[s + 1]
    i_d = (ld_ - fl) / ld
    i_q = lq_ / lq
    wr = p * (gen[8] * w0 + y[n + dof])
    out[s] = -gen[7] * i_d - rs * (ld_ - fl) / ld + wr * lq_
    out[s + 1] = -gen[7] * i_q - rs * lq_ / lq - wr * ld_
    force[dof] += 1.5 * p * (fl * i_q + (ld - lq) * i_d * i_q)
    for i in range(n):
        out[i] = y[n + i]
        out[n + i] = force[i] / J[i]


@njit(cache=True)
def _angle(s, t, y, n, sw_i, sw_c, sw_n, sw_offset, sw_rate, w0):
    a = sw_rate[s] * w0 * t + sw_offset[s]
    r = sw_rate[s] * w0
    acc_idx = 0
    for j in range(sw_n[s]):
        a += sw_c[s, j] * y[sw_i[s, j]]
        r += sw_c[s, j] * y[n + sw_i[s, j]]
    return a, r


@njit(cache=True)
def _time_to(dist, v, a):
    if dist <= 0.0:
        return 0.0
    if abs(a) < 1e-300:
        return dist / v if v > 0.0 else np.inf
    disc = v * v + 2.0 * a * dist
    if disc < 0.0:
        return np.inf
    sq = math.sqrt(disc)
    t = 2.0 * dist / (v + sq) if v >= 0.0 else (sq - v) / a
    return t if t > 0.0 else np.inf


@njit(cache=True)
def _integrate(y0, duration, fs, m, rec_el, n, J, rows_i, rows_c, rows_n, C, levels, el_switch, mean_k, fe,
               fsw, fsingle, fdouble, act, sw_i, sw_c, sw_n, sw_offset, sw_rate, sw_b1, mot, gen, w0):
    ns_ = y0.shape[0]
    n_out = int(math.floor(duration * fs * (1.0 + 1e-12))) + 1
    Y = np.empty((n_out, ns_))
    K = np.empty(n_out)
    y = y0.copy()
    nsw = sw_b1.shape[0]
    seg = np.zeros(nsw, np.int64)
    target = np.zeros(nsw)
    # modes and next boundaries at t = 0, entering side at a boundary (dynamics/ set_modes)
    for s in range(nsw):
        a, r = _angle(s, 0.0, y, n, sw_i, sw_c, sw_n, sw_offset, sw_rate, w0)
        nud = max(ANGLE_TOL, abs(r) * EVENT_GROUP_TIME)
        x = (a + nud) % TWO_PI
        seg[s] = 1 if x >= sw_b1[s] else 0
        xr = a % TWO_PI
        d0 = sw_b1[s] - xr
        if d0 <= nud:
            d0 += TWO_PI
        d1 = TWO_PI - xr
        if d1 <= nud:
            d1 += TWO_PI
        target[s] = a + min(d0, d1)
    k = np.zeros(levels.shape[0])
    _stiffness(seg, levels, el_switch, mean_k, fe, fsw, fsingle, fdouble, k)
    force = np.zeros(n)
    k1 = np.zeros(ns_); k2 = np.zeros(ns_); k3 = np.zeros(ns_); k4 = np.zeros(ns_); tmp = np.zeros(ns_)
    pred = np.zeros(act.shape[0])
    Y[0] = y
    K[0] = k[rec_el]
    h = 1.0 / (fs * m)
    t = 0.0
    n_steps = 0
    n_events = 0
    for io in range(1, n_out):
        for sub in range(m):
            t_end = (io - 1) / fs + (sub + 1) * h
            while t < t_end - 1e-15:
                _rhs(t, y, k, k1, n, J, rows_i, rows_c, rows_n, C, mot, gen, w0, force)
                hh = t_end - t
                best = np.inf
                for j in range(act.shape[0]):
                    s = act[j]
                    a, r = _angle(s, t, y, n, sw_i, sw_c, sw_n, sw_offset, sw_rate, w0)
                    acc = 0.0
                    for q in range(sw_n[s]):
                        acc += sw_c[s, q] * k1[n + sw_i[s, q]]
                    pred[j] = _time_to(target[s] - a, r, acc)
                    if pred[j] < best:
                        best = pred[j]
                cut = best < hh
                if cut:
                    hh = max(best, 1e-13)
                for i in range(ns_):
                    tmp[i] = y[i] + 0.5 * hh * k1[i]
                _rhs(t + 0.5 * hh, tmp, k, k2, n, J, rows_i, rows_c, rows_n, C, mot, gen, w0, force)
                for i in range(ns_):
                    tmp[i] = y[i] + 0.5 * hh * k2[i]
                _rhs(t + 0.5 * hh, tmp, k, k3, n, J, rows_i, rows_c, rows_n, C, mot, gen, w0, force)
                for i in range(ns_):
                    tmp[i] = y[i] + hh * k3[i]
                _rhs(t + hh, tmp, k, k4, n, J, rows_i, rows_c, rows_n, C, mot, gen, w0, force)
                for i in range(ns_):
                    y[i] += hh / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                t = t_end if not cut else t + hh
                n_steps += 1
                # switch every boundary reached (predicted in this sub-step, or passed anyway)
                changed = False
                for j in range(act.shape[0]):
                    s = act[j]
                    a, r = _angle(s, t, y, n, sw_i, sw_c, sw_n, sw_offset, sw_rate, w0)
                    tol = max(ANGLE_TOL, abs(r) * EVENT_GROUP_TIME)
                    if (cut and pred[j] <= hh + EVENT_GROUP_TIME) or a >= target[s] - tol:
                        if seg[s] == 0:
                            seg[s] = 1
                            target[s] += TWO_PI - sw_b1[s]
                        else:
                            seg[s] = 0
                            target[s] += sw_b1[s]
                        changed = True
                if changed:
                    n_events += 1
                    _stiffness(seg, levels, el_switch, mean_k, fe, fsw, fsingle, fdouble, k)
        Y[io] = y
        K[io] = k[rec_el]
    return Y, K, n_steps, n_events


def run(tb: NumpyTestbed, duration: float, fs: float, steps_per_sample: int = 1,
        record_element: str = "stage2.ring_planet1"):
    """Integrate from the steady state; returns (t, Y, k_rec, steps, events)."""
    p = pack(tb)
    rec = tb.element_names.index(record_element)
    Y, K, steps, events = _integrate(tb.initial_state(), float(duration), float(fs), int(steps_per_sample), rec, *p)
    t = np.arange(Y.shape[0]) / fs
    return t, Y, K, steps, events


def warm_up(tb: NumpyTestbed):
    run(tb, 1e-3, 50_000.0, 1)
