"""The testbed's equations written again in numpy, from the same model description, for the
peers to integrate (scipy ``solve_ivp``, SUNDIALS, diffrax, numba).

This is a benchmark baseline, not a second implementation of empt: it handles exactly the
components the testbed uses (``pmsm`` with vector control or a resistive load, ``coupling`` with a
stiffness, ``rigid``, ``planetary`` with rectangular mesh stiffness and annulus/sun tooth faults,
constant speed command) and raises ``NotImplementedError`` for anything else. It follows
docs/model.md and ``crates/empt_core/src/{model,dynamics}.rs``:

- deviation coordinates ``theta = kappa Phi(t) + q`` with ``kappa`` the rigid-body mode
  (null space of the deflection rows, ``kappa[motor] = 1``), ``Phi = w0 t``;
- every elastic element a spring-damper along ``d = a^T q``; mesh damping from a damping ratio
  of the mesh's two-inertia mode at mean stiffness, coupling damping by (2.5);
- rectangular mesh stiffness (``k_max`` over the first ``eps - 1`` of the cycle), mesh angles
  ``N_a (theta_c + psi_i)`` and ``N_s (theta_s - theta_c - psi_i)``; a tooth fault lowers the
  stiffness while the damaged tooth is in contact (window ``eps 2 pi / N`` of the faulty gear's
  angle);
- PMSM flux form (5.1)-(5.2), torque (2.10) corrected, motor convention; vector control with
  ``i_d* = 0``, PI speed and current loops with back-EMF decoupling, voltage limit; the load
  machine into a resistor solved for the torque on the high-resistance branch.

State ``y = [q (free DOFs), u, motor (lambda_d, lambda_q, x_w, x_d, x_q), generator
(lambda_d, lambda_q)]``, the core's order.
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import brentq, minimize_scalar

TWO_PI = 2.0 * math.pi
ANGLE_TOL = 1e-9  # rad: a boundary within this counts as reached (crates/empt_core/src/dynamics/events.rs)
EVENT_GROUP_TIME = 1e-10  # s: events closer than this are simultaneous


def _pmsm_torque(p, flux, ld, lq, i_d, i_q):
    return 1.5 * p * (flux * i_q + (ld - lq) * i_d * i_q)


def _resistive_steady_currents(m, r_load, w_m):
    wr = m["p"] * w_m
    rt = r_load + m["rs"]
    i_q = -wr * m["flux"] * rt / (rt * rt + wr * wr * m["ld"] * m["lq"])
    i_d = wr * m["lq"] * i_q / rt
    return i_d, i_q


def _resistance_for_torque(m, torque, w_m):
    """High-resistance solution of T(R) = torque (the bank's branch)."""
    def absorbed(log_r):
        i_d, i_q = _resistive_steady_currents(m, math.exp(log_r), w_m)
        return -_pmsm_torque(m["p"], m["flux"], m["ld"], m["lq"], i_d, i_q) * math.copysign(1.0, w_m)

    peak = minimize_scalar(lambda x: -absorbed(x), bounds=(math.log(1e-6), math.log(1e9)),
                           method="bounded", options={"xatol": 1e-12}).x
    if absorbed(peak) < torque:
        raise ValueError("load torque above what a resistor can absorb")
    return math.exp(brentq(lambda x: absorbed(x) - torque, peak, math.log(1e12), xtol=1e-14))


class NumpyTestbed:
    """Assembled testbed equations; ``rhs(t, y)`` (modes from the state) and
    ``rhs_modes(t, y, seg)`` (modes held) in numpy."""

    def __init__(self, spec: dict):
        comps = spec["components"]
        nodes, inertia = [], []

        def node(name, j):
            nodes.append(name)
            inertia.append(j)
            return len(nodes) - 1

        port = {}
        raw_el = []  # dict(row=[(node, c)], k_levels, switch, mean_k, zeta, damping, name, faults)
        raw_sw = []  # dict(coef=[(node, c)], offset, b1)
        machines = []
        ref = None
        for c in comps:
            ty = c["type"]
            if ty == "pmsm":
                n = node(c["name"], c["inertia"])
                port[c["name"]] = n
                machines.append((n, c))
                if c["drive"]["kind"] == "vector_control" and ref is None:
                    sp = c["drive"]["speed"]
                    if sp["kind"] != "constant":
                        raise NotImplementedError("only a constant speed command")
                    ref = (n, sp["rpm"] * math.pi / 30.0)
            elif ty == "planetary":
                p = c["planets"]
                ns, na, npl = c["teeth_sun"], c["teeth_ring"], c["teeth_planet"]
                rbs, rbp, rbc = c["base_radius_sun"], c["base_radius_planet"], c["base_radius_carrier"]
                psi = c.get("planet_angles") or [TWO_PI * i / p for i in range(p)]
                gamma = TWO_PI * c.get("sun_ring_phase", 0.0)
                sun = node(f"{c['name']}.sun", c["inertia_sun"])
                car = node(f"{c['name']}.carrier", c["inertia_carrier"] + p * c["planet_mass"] * rbc * rbc)
                pl = [node(f"{c['name']}.planet{i + 1}", c["inertia_planet"]) for i in range(p)]
                port[f"{c['name']}.sun"], port[f"{c['name']}.carrier"] = sun, car
                for i in range(p):
                    port[f"{c['name']}.planet{i + 1}"] = pl[i]
                meshes = {}
                for which in ("sun_mesh", "ring_mesh"):
                    m = c[which]
                    st = m["stiffness"]
                    if st["kind"] != "rectangular" or m.get("half_backlash", 0.0) or m.get("transmission_error"):
                        raise NotImplementedError("only rectangular stiffness without backlash or TE")
                    eps = st.get("contact_ratio", 1.6)
                    if not 1.0 < eps < 2.0:
                        raise NotImplementedError("contact ratio strictly between 1 and 2")
                    mean_k = st["k_max"] * (eps - 1.0) + st["k_min"] * (2.0 - eps)
                    meshes[which] = dict(levels=(st["k_max"], st["k_min"]), b1=TWO_PI * (eps - 1.0),
                                         eps=eps, mean_k=mean_k, zeta=m.get("damping_ratio", 0.05),
                                         damping=m.get("damping"))
                for i in range(p):
                    sw_sun = len(raw_sw)
                    raw_sw.append(dict(coef=[(sun, ns), (car, -ns)], offset=-ns * psi[i], b1=meshes["sun_mesh"]["b1"]))
                    sw_ring = len(raw_sw)
                    raw_sw.append(dict(coef=[(car, na)], offset=na * psi[i] + gamma, b1=meshes["ring_mesh"]["b1"]))
                    faults = {"sun_mesh": [], "ring_mesh": []}
                    for f in c.get("faults", []):
                        drop = f["stiffness_drop"]
                        ds, dd = (drop, drop) if np.isscalar(drop) else tuple(drop)
                        gear = f["gear"]
                        if gear in ("annulus", "ring"):
                            teeth, which, base = na, "ring_mesh", raw_sw[sw_ring]
                        elif gear == "sun":
                            teeth, which, base = ns, "sun_mesh", raw_sw[sw_sun]
                        else:
                            raise NotImplementedError("planet tooth faults")
                        eps = meshes[which]["eps"]
                        idx = len(raw_sw)
                        raw_sw.append(dict(coef=[(n_, cc / teeth) for n_, cc in base["coef"]],
                                           offset=base["offset"] / teeth - TWO_PI * f.get("tooth", 0) / teeth,
                                           b1=min(TWO_PI * eps / teeth, TWO_PI * 0.999)))
                        faults[which].append((idx, ds, dd))
                    for which, row, swi in (("sun_mesh", [(sun, rbs), (pl[i], rbp), (car, -rbc)], sw_sun),
                                            ("ring_mesh", [(pl[i], -rbp), (car, -rbc)], sw_ring)):
                        m = meshes[which]
                        raw_el.append(dict(name=f"{c['name']}.{which[:-5]}_planet{i + 1}", row=row,
                                           levels=m["levels"], switch=swi, mean_k=m["mean_k"],
                                           zeta=m["zeta"], damping=m["damping"], faults=faults[which]))
            elif ty in ("coupling", "rigid"):
                pass
            else:
                raise NotImplementedError(f"component type {ty}")
        parent = list(range(len(nodes)))

        def find(x):
            while parent[x] != x:
                x = parent[x]
            return x

        for c in comps:
            if c["type"] == "rigid":
                a, b = find(port[c["between"][0]]), find(port[c["between"][1]])
                if a != b:
                    parent[b] = a
        for c in comps:
            if c["type"] == "coupling":
                if "stiffness" not in c:
                    raise NotImplementedError("coupling given by shaft geometry")
                a, b = port[c["between"][0]], port[c["between"][1]]
                j = c.get("inertia", 0.0)
                inertia[a] += 0.5 * j
                inertia[b] += 0.5 * j
                k = c["stiffness"]
                raw_el.append(dict(name=c["name"], row=[(a, 1.0), (b, -1.0)], levels=(k, k), switch=-1,
                                   mean_k=k, zeta=c.get("damping_ratio", 0.02), damping=c.get("damping"),
                                   faults=[]))
        roots = []
        for i in range(len(nodes)):
            r = find(i)
            if r not in roots:
                roots.append(r)
        dof_of = [roots.index(find(i)) for i in range(len(nodes))]
        n = len(roots)
        self.n_free = n
        self.dof_names = [nodes[r] for r in roots]
        self.J = np.zeros(n)
        for i in range(len(nodes)):
            self.J[dof_of[i]] += inertia[i]
        self.ports = {k: dof_of[v] for k, v in port.items()}

        def dense(row):
            a = np.zeros(n)
            for nd, cc in row:
                a[dof_of[nd]] += cc
            return a

        ne = len(raw_el)
        self.element_names = [e["name"] for e in raw_el]
        self.A = np.array([dense(e["row"]) for e in raw_el])
        self.levels = np.array([e["levels"] for e in raw_el], dtype=float)
        self.el_switch = np.array([e["switch"] for e in raw_el])
        self.mean_k = np.array([e["mean_k"] for e in raw_el])
        inv_m = (self.A ** 2 / self.J).sum(axis=1)
        self.C = np.array([e["damping"] if e["damping"] is not None
                           else 2.0 * e["zeta"] * math.sqrt(e["mean_k"] / inv_m[i])
                           for i, e in enumerate(raw_el)])
        self.fault_el = np.array([i for i, e in enumerate(raw_el) for _ in e["faults"]], dtype=int)
        self.fault_sw = np.array([f[0] for e in raw_el for f in e["faults"]], dtype=int)
        self.fault_single = np.array([f[1] for e in raw_el for f in e["faults"]], dtype=float)
        self.fault_double = np.array([f[2] for e in raw_el for f in e["faults"]], dtype=float)
        self.S = np.array([dense(s["coef"]) for s in raw_sw])
        self.sw_offset = np.array([s["offset"] for s in raw_sw])
        self.sw_b1 = np.array([s["b1"] for s in raw_sw])
        active = np.zeros(len(raw_sw), dtype=bool)
        active[self.el_switch[self.el_switch >= 0]] = True
        active[self.fault_sw] = True
        self.sw_active = active

        # rigid-body mode
        u, s, vt = np.linalg.svd(np.vstack([self.A, np.zeros((max(0, n - ne), n))]))
        null = np.nonzero(s <= 1e-9 * s.max())[0]
        if len(null) != 1:
            raise ValueError("the train must have exactly one rigid-body mode")
        self.ref = dof_of[ref[0]]
        kv = vt[null[0]]
        self.kappa = kv / kv[self.ref]
        r = np.round(self.kappa * 1e12) / 1e12
        self.kappa = np.where(np.abs(r - self.kappa) < 1e-13, r, self.kappa)
        self.w0 = ref[1]
        self.sw_rate = self.S @ self.kappa  # angle per rad of nominal rotation

        # machines
        j_rigid = float(np.sum(self.J * self.kappa ** 2))
        self.machines = []
        state = 2 * n
        for nd, c in machines:
            m = dict(name=c["name"], dof=dof_of[nd], p=float(c.get("pole_pairs", 2)), rs=c["rs"], ld=c["ld"],
                     lq=c["lq"], flux=c["flux_linkage"], state=state)
            d = c["drive"]
            if d["kind"] == "vector_control":
                wc, ws = TWO_PI * 500.0, TWO_PI * 5.0
                kt = 1.5 * m["p"] * m["flux"]
                jm = j_rigid / self.kappa[m["dof"]] ** 2
                m["kind"] = "vc"
                m["kp_w"] = d.get("speed_kp") or ws * jm / kt
                m["ki_w"] = d.get("speed_ki") or m["kp_w"] * ws / 4.0
                m["kp_d"], m["kp_q"] = (d["current_kp"],) * 2 if d.get("current_kp") else (wc * m["ld"], wc * m["lq"])
                m["ki_d"] = m["ki_q"] = d.get("current_ki") or wc * m["rs"]
                m["v_max"] = d.get("v_max") or 380.0 * math.sqrt(2.0 / 3.0)
                state += 5
            elif d["kind"] == "resistive_load":
                w = self.w0 * self.kappa[m["dof"]]
                if d.get("resistance") is not None:
                    m["R"] = d["resistance"]
                elif d.get("torque") is not None:
                    m["R"] = _resistance_for_torque(m, d["torque"], w)
                else:
                    m["R"] = _resistance_for_torque(m, d["power"] / abs(w), w)
                m["kind"] = "res"
                state += 2
            else:
                raise NotImplementedError(f"drive {d['kind']}")
            self.machines.append(m)
        self.n_states = state
        if [m["kind"] for m in self.machines] != ["vc", "res"]:
            raise NotImplementedError("one vector-controlled motor, then one resistive load")
        self.motor, self.gen = self.machines
        self.n_rhs = 0
        # precomputed pieces of the hot path
        self._lev0 = self.levels[:, 0].copy()
        self._sw_el = np.nonzero(self.el_switch >= 0)[0]
        self._sw_of = self.el_switch[self._sw_el]
        self._nf = len(self.fault_el)
        self._fault_mat = np.zeros((ne, self._nf))
        self._fault_mat[self.fault_el, np.arange(self._nf)] = 1.0
        self._AT = np.ascontiguousarray(self.A.T)
        mo, ge = self.motor, self.gen
        self._mo = tuple(float(mo[x]) for x in ("p", "rs", "ld", "lq", "flux", "kp_w", "ki_w", "kp_d", "ki_d",
                                                 "kp_q", "ki_q", "v_max")) + (float(self.kappa[mo["dof"]]),)
        self._ge = tuple(float(ge[x]) for x in ("p", "rs", "ld", "lq", "flux", "R")) + (float(self.kappa[ge["dof"]]),)
        self._mo_i = (mo["state"], mo["dof"])
        self._ge_i = (ge["state"], ge["dof"])

    # ---------------------------------------------------------------- modes and stiffness
    def angles(self, t, y):
        """Unreduced switch angles and rates."""
        n = self.n_free
        phi = self.w0 * t
        a = self.sw_rate * phi + self.sw_offset + self.S @ y[:n]
        r = self.sw_rate * self.w0 + self.S @ y[n:2 * n]
        return a, r

    def segments(self, t, y, nudge=True):
        """Segment (0 or 1) of every switch; at a boundary, the one the motion enters."""
        a, r = self.angles(t, y)
        if nudge:
            a = a + np.sign(r) * np.maximum(ANGLE_TOL, np.abs(r) * EVENT_GROUP_TIME)
        x = np.mod(a, TWO_PI)
        return (x >= self.sw_b1).astype(np.int64)

    def stiffness(self, seg):
        k = self._lev0.copy()
        k[self._sw_el] = self.levels[self._sw_el, seg[self._sw_of]]
        if self._nf:
            on = seg[self.fault_sw] == 0
            base = k[self.fault_el]
            drop = np.where(base > self.mean_k[self.fault_el], self.fault_double, self.fault_single)
            k -= self._fault_mat @ np.where(on, drop, 0.0)
        return np.maximum(k, 0.0)

    def next_targets(self, t, y):
        """Unreduced angle of every switch's next boundary along the motion (rates > 0)."""
        a, r = self.angles(t, y)
        x = np.mod(a, TWO_PI)
        nudge = np.maximum(ANGLE_TOL, np.abs(r) * EVENT_GROUP_TIME)
        d0 = self.sw_b1 - x
        d0 = np.where(d0 <= nudge, d0 + TWO_PI, d0)
        d1 = TWO_PI - x
        d1 = np.where(d1 <= nudge, d1 + TWO_PI, d1)
        dist = np.minimum(d0, d1)
        if np.any(r[self.sw_active] <= 0):
            raise NotImplementedError("a switch angle turned backwards")
        return a + dist

    # ---------------------------------------------------------------- equations
    def rhs_k(self, t, y, k):
        """``ydot`` with element stiffnesses ``k``."""
        self.n_rhs += 1
        n = self.n_free
        q, u = y[:n], y[n:2 * n]
        force = -(self._AT @ (k * (self.A @ q) + self.C * (self.A @ u)))
        ydot = np.empty_like(y)
        w = self.w0
        p, rs, ld, lq, fl, kp_w, ki_w, kp_d, ki_d, kp_q, ki_q, v_max, kap = self._mo
        s, dof = self._mo_i
        # motor, vector control with i_d* = 0 (2.14)
        ld_, lq_, xw, xd, xq = y[s:s + 5].tolist()
        i_d, i_q = (ld_ - fl) / ld, lq_ / lq
        wm = kap * w + u[dof]
        wr = p * wm
        e_w = w - wm
        e_d, e_q = -i_d, kp_w * e_w + xw - i_q
        v_d = kp_d * e_d + xd - wr * lq * i_q
        v_q = kp_q * e_q + xq + wr * (ld * i_d + fl)
        mag = math.hypot(v_d, v_q)
        if mag > v_max:
            v_d, v_q = v_d * v_max / mag, v_q * v_max / mag
        ydot[s:s + 5] = (v_d - rs * (ld_ - fl) / ld + wr * lq_, v_q - rs * lq_ / lq - wr * ld_,
                         ki_w * e_w, ki_d * e_d, ki_q * e_q)
        force[dof] += 1.5 * p * (fl * i_q + (ld - lq) * i_d * i_q)  # (2.10) corrected
        # generator into the resistor, v_dq = -R i_dq
        p, rs, ld, lq, fl, R, kap = self._ge
        s, dof = self._ge_i
        ld_, lq_ = y[s], y[s + 1]
        i_d, i_q = (ld_ - fl) / ld, lq_ / lq
        wr = p * (kap * w + u[dof])
        ydot[s] = -R * i_d - rs * (ld_ - fl) / ld + wr * lq_  # (5.1)
        ydot[s + 1] = -R * i_q - rs * lq_ / lq - wr * ld_
        force[dof] += 1.5 * p * (fl * i_q + (ld - lq) * i_d * i_q)
        ydot[:n] = u
        ydot[n:2 * n] = force / self.J  # constant speed command: no nominal acceleration
        return ydot

    def rhs(self, t, y):
        """Right-hand side with the stiffness evaluated from the state (no event location)."""
        return self.rhs_k(t, y, self.stiffness(self.segments(t, y, nudge=False)))

    # ---------------------------------------------------------------- steady state, outputs
    def initial_state(self):
        """Steady operating point, as the core's ``initial_state``."""
        n = self.n_free
        y = np.zeros(self.n_states)
        torque = np.zeros(n)
        mo, ge = self.motor, self.gen
        wg = self.w0 * self.kappa[ge["dof"]]
        i_d, i_q = _resistive_steady_currents(ge, ge["R"], wg)
        y[ge["state"]] = ge["ld"] * i_d + ge["flux"]
        y[ge["state"] + 1] = ge["lq"] * i_q
        tg = _pmsm_torque(ge["p"], ge["flux"], ge["ld"], ge["lq"], i_d, i_q)
        torque[ge["dof"]] += tg
        balance = self.kappa[ge["dof"]] * tg
        t_m = -balance / self.kappa[mo["dof"]]
        iq_m = t_m / (1.5 * mo["p"] * mo["flux"])
        s = mo["state"]
        y[s], y[s + 1], y[s + 2], y[s + 3], y[s + 4] = mo["flux"], mo["lq"] * iq_m, iq_m, 0.0, mo["rs"] * iq_m
        torque[mo["dof"]] += t_m
        k = self.stiffness(self.segments(0.0, y))
        K = (self.A.T * k) @ self.A
        q = np.linalg.pinv(K, rcond=1e-10) @ torque
        q -= q[self.ref] * self.kappa
        y[:n] = q
        return y

    def element_force(self, e, y, k):
        n = self.n_free
        return k[e] * (self.A[e] @ y[:n]) + self.C[e] * (self.A[e] @ y[n:2 * n])

    def generator_currents(self, t, y):
        """Generator phase currents (amplitude-invariant inverse Park at the rotor angle)."""
        ge = self.gen
        n = self.n_free
        y = np.atleast_2d(y)
        i_d = (y[:, ge["state"]] - ge["flux"]) / ge["ld"]
        i_q = y[:, ge["state"] + 1] / ge["lq"]
        theta = self.kappa[ge["dof"]] * self.w0 * np.asarray(t) + y[:, ge["dof"]]
        th = ge["p"] * theta
        return np.stack([i_d * np.cos(th - sh) - i_q * np.sin(th - sh)
                         for sh in (0.0, TWO_PI / 3, -TWO_PI / 3)], axis=-1)


def error_scales(tb: NumpyTestbed) -> np.ndarray:
    """Absolute error scale of each state, as the core's (integrate/driver.rs `state_scales`): angles
    1e-5 rad, speeds 2 pi 1000 x 1e-5 rad/s, fluxes lambda_f, speed integrator 1 A, current
    integrators 10 V. Multiply by rtol for an `atol`."""
    n = tb.n_free
    sc = np.full(tb.n_states, 1e-5)
    sc[n:2 * n] = 1e-5 * TWO_PI * 1000.0
    for m in tb.machines:
        s = m["state"]
        sc[s:s + 2] = m["flux"]
        if m["kind"] == "vc":
            sc[s + 2] = 1.0
            sc[s + 3:s + 5] = 10.0
    return sc


class WallClockExceeded(RuntimeError):
    pass


def solve_ivp_run(tb: NumpyTestbed, duration, fs, method, rtol, *, located=False, max_wall=60.0):
    """scipy ``solve_ivp`` from the steady state; outputs on the fs grid.

    ``located=False``: the RHS evaluates the stiffness from the state (what a user writes).
    ``located=True``: modes held between switches; one terminal event function (the largest
    overshoot of any switch angle past its next boundary) stops the solver at the first switch,
    the modes switch (entering side) and the solver restarts there.
    Raises :class:`WallClockExceeded` (with the time reached) past ``max_wall`` seconds.
    Returns (t, Y, k_rec_or_None, info).
    """
    from scipy.integrate import solve_ivp

    n_out = int(np.floor(duration * fs * (1 + 1e-12))) + 1
    t_eval = np.arange(n_out) / fs
    y0 = tb.initial_state()
    atol = rtol * error_scales(tb)
    start = time.perf_counter()
    state = {"t": 0.0}

    def guard(t):
        state["t"] = t
        if time.perf_counter() - start > max_wall:
            raise WallClockExceeded(t)

    if not located:
        def f(t, y):
            guard(t)
            return tb.rhs(t, y)
        sol = solve_ivp(f, (0.0, t_eval[-1]), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(sol.message)
        return t_eval, sol.y.T, None, {"nfev": sol.nfev, "restarts": 0}
    Y = np.empty((n_out, tb.n_states))
    K = np.empty((n_out, tb.A.shape[0]))
    t, y = 0.0, y0
    seg = tb.segments(t, y)
    k = tb.stiffness(seg)
    Y[0], K[0] = y, k
    i_next = 1
    nfev = restarts = 0
    act = tb.sw_active
    first = None
    while i_next < n_out:
        target = tb.next_targets(t, y)[act]

        def f(tt, yy, k=k):
            guard(tt)
            return tb.rhs_k(tt, yy, k)

        def ev(tt, yy, target=target):
            return float(np.max(tb.angles(tt, yy)[0][act] - target))
        ev.terminal, ev.direction = True, 1.0
        te = t_eval[i_next:]
        sol = solve_ivp(f, (t, t_eval[-1]), y, method=method, t_eval=te, rtol=rtol, atol=atol,
                        events=ev, first_step=first)
        if sol.status < 0:
            raise RuntimeError(sol.message)
        nfev += sol.nfev
        m = len(sol.t)
        if m:
            Y[i_next:i_next + m] = np.asarray(sol.y).T
            K[i_next:i_next + m] = k
            i_next += m
        if sol.status == 1:
            t, y = float(sol.t_events[0][0]), sol.y_events[0][0]
            seg = tb.segments(t, y)
            k = tb.stiffness(seg)
            restarts += 1
            first = None if len(sol.t) < 2 else max(min(np.diff(sol.t).max(), 1e-5), 1e-8)
        else:
            break
    return t_eval, Y, K, {"nfev": nfev, "restarts": restarts}
