"""Hypothesis generators over the Python API of empt, and the sandbox that runs each example.

Used by ``tests/test_fuzz.py``. Every example runs in a separate, long-lived worker process
(:class:`Sandbox`) with a memory limit and a wall-time limit, so that what the issue calls
"hang, abort, panic" cannot take the test run down with it: the parent sees one of

- ``("ok", warnings)``: returned (warnings caught are listed, they are allowed);
- ``("slow", ...)``: a long but valid run, interrupted (SIGALRM raising KeyboardInterrupt, as
  Ctrl-C) after half the time limit, that stopped with ``CancelledError`` (allowed: the run is
  cancellable, which is what "no hang" asks);
- ``("typed", class, message)``: an :class:`empt.EmptError` (allowed);
- ``("untyped", class, message, traceback)``: any other exception (a Python-side bug);
- ``("panic", ...)``: a Rust panic that crossed into Python (``pyo3_runtime.PanicException``);
- ``("memory", ...)``: ``MemoryError``;
- ``("died", signal)``: the worker was killed (an abort, e.g. a failed allocation);
- ``("hang", seconds)``: no answer within the time limit, though interrupted at half of it.

The last four are the Rust side's (issue 14, the lead's): ``test_fuzz`` records them with their
inputs and, unless ``EMPT_FUZZ_STRICT=1``, does not fail on them.

Tiers: ``EMPT_FUZZ_EXAMPLES`` (default 30) examples per generator; ``EMPT_FUZZ_EXAMPLES=2000``
is the long run before a release. ``EMPT_FUZZ_TIMEOUT`` (s, default 10) is the hang limit.
"""
from __future__ import annotations

import math
import multiprocessing as mp
import os
import sys
import tempfile
import traceback
import warnings

import numpy as np
from hypothesis import strategies as st

#: examples per generator (the default tier; raise it for the long-running mode)
EXAMPLES = int(os.environ.get("EMPT_FUZZ_EXAMPLES", "30"))
#: seconds before an example counts as a hang
TIMEOUT = float(os.environ.get("EMPT_FUZZ_TIMEOUT", "10"))
#: fail on Rust-side outcomes too (panic, abort, hang, MemoryError)
STRICT = os.environ.get("EMPT_FUZZ_STRICT", "") not in ("", "0")
#: address-space limit of the worker (bytes): a huge allocation fails instead of swapping
MEMORY_LIMIT = int(float(os.environ.get("EMPT_FUZZ_MEMORY", str(4 * 2 ** 30))))

RUST_SIDE = ("panic", "memory", "died", "hang")


# --- values ------------------------------------------------------------------------------
def nasty_floats():
    """Floats a user or a generator may pass: NaN, +-inf, huge, tiny, negative, zero."""
    return st.one_of(
        st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, -0.0, 1e308, -1e308,
                         1e-300, 5e-324, -1.0, 1e20, 1e-12, 2.0 ** 53]),
        st.floats(allow_nan=True, allow_infinity=True),
    )


def nasty_values():
    """Anything that may land where a number is expected."""
    return st.one_of(
        nasty_floats(),
        st.integers(min_value=-2 ** 70, max_value=2 ** 70),
        st.sampled_from([True, False, None, "", "ten", "1e3", "nan", [], [1.0, 2.0], {},
                         {"kind": "constant"}, 2 ** 64 - 1, 2 ** 62, 10 ** 12, -1]),
        st.text(max_size=8),
    )


def plausible(scale: float):
    """Values near a parameter's scale, mostly valid, sometimes not."""
    return st.one_of(
        st.floats(min_value=scale * 1e-3, max_value=scale * 1e3, allow_nan=False),
        nasty_values(),
    )


# --- model descriptions ------------------------------------------------------------------
#: override paths of the testbed with a typical value
MODEL_PATHS = {
    "coupling1.stiffness": 1290.0, "coupling2.stiffness": 5.4e4, "coupling2.inertia": 0.0088,
    "coupling2.damping": 1.0, "coupling2.damping_ratio": 0.02,
    "motor.inertia": 0.013, "motor.rs": 1.28, "motor.ld": 0.039, "motor.lq": 0.16,
    "motor.flux_linkage": 0.66, "motor.pole_pairs": 2, "motor.encoder_ppr": 1024,
    "motor.drive.speed_kp": 1.0, "motor.drive.speed_ki": 10.0, "motor.drive.current_kp": 100.0,
    "motor.drive.current_ki": 1000.0, "motor.drive.v_max": 600.0,
    "motor.drive.speed.rpm": 600.0,
    "generator.drive.torque": 12.1, "generator.drive.resistance": 16.7,
    "generator.drive.power": 760.0, "generator.encoder_ppr": 1024,
    "generator.leakage_inductance": 1e-3,
    "stage2.inertia_carrier": 0.0132, "stage2.inertia_sun": 2.25e-4,
    "stage2.planet_mass": 0.576, "stage2.base_radius_sun": 0.0259,
    "stage2.teeth_sun": 28, "stage2.teeth_ring": 84, "stage2.planets": 4,
    "stage2.ring_mesh.stiffness.k_min": 1.4e8, "stage2.ring_mesh.stiffness.k_max": 2e8,
    "stage2.ring_mesh.stiffness.contact_ratio": 1.6, "stage2.ring_mesh.damping_ratio": 0.05,
    "stage2.ring_mesh.half_backlash": 1e-5, "stage2.sun_ring_phase": 0.0,
}


@st.composite
def model_overrides(draw):
    """``{path: value}`` for :func:`empt.testbed` (1 to 3 paths), and maybe a tooth fault."""
    paths = draw(st.lists(st.sampled_from(sorted(MODEL_PATHS)), min_size=1, max_size=3,
                          unique=True))
    out = {p: draw(plausible(float(MODEL_PATHS[p]) or 1.0)) for p in paths}
    fault = draw(st.one_of(st.none(), st.fixed_dictionaries({
        "stage": st.sampled_from([1, 2, 3, "stage2", "coupling2"]),
        "gear": st.sampled_from(["annulus", "sun", "planet", "ring", "pinion", "tooth"]),
        "stiffness_drop": st.one_of(plausible(2e7), st.tuples(plausible(3e7), plausible(2e7))),
        "tooth": st.one_of(st.integers(-3, 100), st.just(2 ** 63)),
        "planet": st.integers(-1, 6),
    })))
    return {"overrides": out, "fault": fault}


# --- simulate options --------------------------------------------------------------------
def small_positive(hi: float):
    return st.floats(min_value=hi * 1e-2, max_value=hi, allow_nan=False)


@st.composite
def simulate_options(draw):
    """Options of :func:`empt.simulate`, tiny when valid (<= 0.02 s, <= 5 kHz)."""
    opts = {
        "duration": draw(st.one_of(small_positive(0.02), nasty_values())),
        "fs": draw(st.one_of(small_positive(5000.0), nasty_values())),
    }
    if draw(st.booleans()):
        opts["dt"] = draw(st.one_of(st.floats(1e-6, 1e-3), nasty_values()))
    if draw(st.booleans()):
        opts["method"] = draw(st.sampled_from(["galpha", "dopri5", "tsit5", "exponential", "euler", "", 3, None]))
    if draw(st.booleans()):
        opts["rtol"] = draw(st.one_of(st.floats(1e-9, 1e-2), nasty_values()))
    if draw(st.booleans()):
        opts["channels"] = draw(st.one_of(
            st.lists(st.sampled_from(["generator.i_abc", "generator.speed", "motor.i_q",
                                      "coupling2.twist", "generator.speeed", "", "t"]),
                     max_size=4),
            st.text(max_size=20), nasty_values()))
    opts["settle"] = draw(st.one_of(st.just(0.0), st.floats(0, 0.02), st.just("auto"),
                                    nasty_values()))
    if draw(st.integers(0, 4)) == 0:
        opts["initial"] = draw(st.one_of(
            st.dictionaries(st.sampled_from(["generator", "motor", "stage2.sun", "nope"]),
                            st.tuples(nasty_floats(), nasty_floats()), max_size=2),
            nasty_values()))
    return opts


# --- detection ---------------------------------------------------------------------------
@st.composite
def detect_inputs(draw):
    """A current array, an angle array, fs and pipeline parameters for resonance_residual."""
    n = draw(st.integers(0, 3000))
    fs = draw(st.one_of(st.sampled_from([1000.0, 2000.0, 5000.0]), nasty_values()))
    kind = draw(st.sampled_from(["ramp", "random", "const", "nan", "short", "huge_end",
                                 "staircase"]))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    speed = draw(st.sampled_from([2 * np.pi * 10, 2 * np.pi * 0.01, 2 * np.pi * 1000, 0.0]))
    t = np.arange(n) / 2000.0
    if kind == "ramp":
        angle = speed * t
    elif kind == "random":
        angle = rng.normal(size=n) * 10
    elif kind == "const":
        angle = np.zeros(n)
    elif kind == "nan":
        angle = speed * t
        if n:
            angle[rng.integers(0, n)] = np.nan
    elif kind == "short":
        angle = speed * t[: max(n - 1, 0)]
    elif kind == "huge_end":
        angle = speed * t
        if n:
            angle[-1] = 1e300
    else:
        angle = np.floor(speed * t / (2 * np.pi / 64)) * (2 * np.pi / 64)
    ncol = draw(st.sampled_from([3, 2, 1]))
    current = rng.normal(size=(n, ncol)) + np.sin(np.outer(angle if angle.size == n
                                                             else np.zeros(n),
                                                             np.ones(ncol)))
    if draw(st.integers(0, 5)) == 0 and n:
        current[rng.integers(0, n), 0] = draw(st.sampled_from([np.nan, np.inf, 1e308]))
    params = {}
    for key, scale in (("mesh_order", 21.0), ("mesh_frequency_hz", 210.0),
                       ("fault_frequency_hz", 10.0), ("fault_order", 1.0),
                       ("nominal_speed_hz", 10.0), ("period_revs", 4.0)):
        if draw(st.integers(0, 2)) == 0:
            params[key] = draw(plausible(scale))
    if "mesh_order" not in params and "mesh_frequency_hz" not in params:
        params["mesh_order"] = 21.0
    if draw(st.booleans()):
        params["band_hz"] = draw(st.one_of(st.tuples(plausible(400.0), plausible(500.0)),
                                           nasty_values()))
    for key, hi in (("n_mesh_harmonics", 5), ("zero_width", 3), ("n_sidebands", 4),
                    ("samples_per_rev", 512), ("n_revs", 4), ("pole_pairs", 2)):
        if draw(st.integers(0, 2)) == 0:
            params[key] = draw(st.one_of(st.integers(-2, hi * 2), nasty_values()))
    if draw(st.integers(0, 3)) == 0:
        params["component"] = draw(st.sampled_from(["q", "d", "magnitude", "x", 1]))
    if draw(st.integers(0, 3)) == 0:
        params["machine_harmonics"] = draw(st.one_of(
            st.lists(plausible(2.0), max_size=4), nasty_values()))
    if draw(st.integers(0, 3)) == 0:
        params["encoder_counts_per_rev"] = draw(st.one_of(st.sampled_from([None, "auto", 64]),
                                                          nasty_values()))
    return {"current": current, "angle": angle, "fs": fs, "params": params}


# --- readers -----------------------------------------------------------------------------
EXTENSIONS = (".csv", ".txt", ".npz", ".mat", ".tdms", ".bin", "")


@st.composite
def reader_inputs(draw):
    """A file (random bytes, or a valid record damaged) and read_measurement options."""
    ext = draw(st.sampled_from(EXTENSIONS))
    how = draw(st.sampled_from(["random", "truncated", "flipped", "valid"]))
    raw = draw(st.binary(max_size=2048)) if how == "random" else b""
    cut = draw(st.floats(0, 1))
    flips = draw(st.lists(st.tuples(st.integers(0, 10 ** 6), st.integers(0, 255)), max_size=8))
    options = {}
    if draw(st.booleans()):
        options["fs"] = draw(st.one_of(st.just(1000.0), nasty_values()))
    if draw(st.integers(0, 3)) == 0:
        options["columns"] = draw(st.one_of(
            st.dictionaries(st.sampled_from(["ia", "ib", "ic", "angle", "time", "x", "tacho"]),
                            st.sampled_from(["ia", "ib", "t", "nope", "time"]), max_size=3),
            nasty_values()))
    if draw(st.integers(0, 3)) == 0:
        options["angle_unit"] = draw(st.sampled_from(["rad", "deg", "rev", "grad", 1]))
    if draw(st.integers(0, 4)) == 0:
        options["pulses_per_rev"] = draw(st.one_of(st.integers(-2, 10), nasty_values()))
    bom = draw(st.booleans())
    return {"ext": ext, "how": how, "raw": raw, "cut": cut, "flips": flips,
            "options": options, "bom": bom}


# --- sweep specs -------------------------------------------------------------------------
def tiny_sweep() -> dict:
    """A tiny valid sweep description: one 0.02 s run of the testbed at 2 kHz."""
    return {
        "base": {"preset": "testbed", "condition": "I",
                 "faults": [{"stage": 2, "gear": "annulus", "stiffness_drop": 0.0}]},
        "runs": 1, "seed": 1, "chunk_size": 1,
        "simulation": {"duration": 0.02, "fs": 2000.0, "settle": 0.0},
        "detection": {"machine_harmonics": "testbed", "band_hz": [400.0, 500.0]},
        "parameters": [{"path": "stage2.faults[0].stiffness_drop", "kind": "uniform",
                        "low": 0.0, "high": 3e7}],
    }


@st.composite
def sweep_specs(draw):
    """A sweep description around a tiny valid one, with fields replaced by odd values."""
    spec = tiny_sweep()
    edits = draw(st.lists(st.sampled_from([
        "runs", "replicates", "seed", "chunk_size", "simulation.duration", "simulation.fs",
        "simulation.settle", "simulation.method", "simulation.dt", "measurement.snr_db",
        "measurement.adc_bits", "measurement.adc_full_scale", "measurement.current",
        "measurement.angle", "detection.band_hz", "detection.n_mesh_harmonics",
        "detection.n_sidebands", "detection.zero_width", "detection.component",
        "detection.stage", "base.condition", "base.preset", "param.path", "param.kind",
        "param.low", "param.high", "param.median", "param.values", "param.num",
        "report.channels", "unknown"]), min_size=1, max_size=3, unique=True))
    for e in edits:
        value = draw(nasty_values())
        if e == "unknown":
            spec["colour"] = value
        elif e.startswith("param."):
            key = e.split(".", 1)[1]
            p = spec["parameters"][0]
            if key == "path":
                p["path"] = draw(st.sampled_from(["coupling2.stiffness", "coupling9.stiffness",
                                                  "measurement.snr_db", "condition",
                                                  "detection.band_hz", "", "a..b"]))
            elif key == "kind":
                p["kind"] = draw(st.sampled_from(["grid", "normal", "log_normal", "choice",
                                                  "fixed", "beta", None]))
            elif key == "median":
                p.update(kind="log_normal", median=value, sigma=0.1)
                p.pop("low", None), p.pop("high", None)
            elif key == "num":
                p.update(kind="grid", start=0.0, stop=2e7, num=value)
                p.pop("low", None), p.pop("high", None)
            else:
                p[key] = value
        elif "." in e:
            table, key = e.split(".", 1)
            spec.setdefault(table, {})[key] = value
        else:
            spec[e] = value
    return spec


# --- what runs in the worker -------------------------------------------------------------
def run_model(overrides, fault):
    import empt

    kw = dict(overrides)
    f = None
    if fault is not None:
        f = empt.ToothFault(**fault)
    model = empt.testbed(fault=f, **kw)
    model.summary()
    empt.simulate(model, 0.01, 2000.0, settle=0)


def run_simulate(opts):
    import empt

    empt.simulate(empt.testbed(), **opts)


def run_detect(current, angle, fs, params):
    import empt

    res = empt.resonance_residual(current, angle, fs, **params)
    _ = res.residual_time, res.fi, repr(res)


def _make_file(d, inp):
    import scipy.io

    n = 64
    t = np.arange(n) / 1000.0
    cols = dict(time=t, ia=np.sin(t), ib=np.cos(t), ic=-np.sin(t), angle=2 * np.pi * 5 * t)
    ext = inp["ext"]
    path = os.path.join(d, "rec" + ext)
    if inp["how"] == "random":
        raw = inp["raw"]
    else:
        src = os.path.join(d, "src" + (ext if ext in (".npz", ".mat") else ".csv"))
        if ext == ".npz":
            np.savez(src, **cols)
        elif ext == ".mat":
            scipy.io.savemat(src, cols)
        else:
            with open(src, "w", encoding="utf-8-sig" if inp["bom"] else "utf-8") as fh:
                fh.write(",".join(cols) + "\n")
                for i in range(n):
                    fh.write(",".join(f"{cols[k][i]:.6g}" for k in cols) + "\n")
        with open(src, "rb") as fh:
            raw = fh.read()
        if inp["how"] == "truncated":
            raw = raw[: int(len(raw) * inp["cut"])]
        elif inp["how"] == "flipped" and raw:
            b = bytearray(raw)
            for pos, val in inp["flips"]:
                b[pos % len(b)] = val
            raw = bytes(b)
    with open(path, "wb") as fh:
        fh.write(raw)
    return path


def run_reader(inp):
    import empt

    with tempfile.TemporaryDirectory() as d:
        path = _make_file(d, inp)
        empt.read_measurement(path, **inp["options"])


def run_sweep(spec):
    import empt

    sw = sys.modules["empt.sweep"]
    plan = sw.SweepPlan(spec)
    if plan.runs <= 2:
        with tempfile.TemporaryDirectory() as d:
            sw.sweep(plan, os.path.join(d, "out"), workers=1, progress=False)
    del empt


RUNNERS = {"model": run_model, "simulate": run_simulate, "detect": run_detect,
           "reader": run_reader, "sweep": run_sweep}


def _serve(conn, memory_limit: int) -> None:
    """The worker: run examples until the pipe closes."""
    try:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (memory_limit, memory_limit))
    except (ImportError, ValueError, OSError):  # pragma: no cover - not on this platform
        pass
    import signal

    import empt
    from empt.errors import CancelledError, EmptError

    def interrupt(signum, frame):
        raise KeyboardInterrupt("fuzz: cancelled after the wall-time budget")

    alarm = hasattr(signal, "setitimer")
    if alarm:
        signal.signal(signal.SIGALRM, interrupt)
    conn.send(("ready",))
    while True:
        try:
            name, kwargs, budget = conn.recv()
        except EOFError:
            return
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                if alarm:
                    # a long but valid run (many simulated seconds) is cancelled like Ctrl-C
                    # after `budget` s: it must stop with CancelledError, else it is a hang
                    signal.setitimer(signal.ITIMER_REAL, budget)
                try:
                    RUNNERS[name](**kwargs)
                finally:
                    if alarm:
                        signal.setitimer(signal.ITIMER_REAL, 0)
                out = ("ok", sorted({w.category.__name__ for w in caught}))
            except (CancelledError, KeyboardInterrupt) as exc:
                out = ("slow", type(exc).__name__, f"cancelled after {budget:g} s: {exc}"[:300])
            except EmptError as exc:
                out = ("typed", type(exc).__name__, str(exc)[:300])
            except MemoryError as exc:
                out = ("memory", type(exc).__name__, str(exc)[:300])
            except BaseException as exc:  # noqa: BLE001 - classify everything
                cls = type(exc)
                if cls.__name__ == "PanicException" or cls.__module__ == "pyo3_runtime":
                    out = ("panic", cls.__name__, str(exc)[:300])
                else:
                    out = ("untyped", f"{cls.__module__}.{cls.__name__}", str(exc)[:300],
                           traceback.format_exc()[-3000:])
        conn.send(out)
    del empt


class Sandbox:
    """A worker process that runs examples, restarted after a crash or a hang."""

    def __init__(self, timeout: float = TIMEOUT, memory_limit: int = MEMORY_LIMIT):
        self.timeout = timeout
        self.memory_limit = memory_limit
        self.proc = None
        self.conn = None
        self.ctx = mp.get_context("spawn")

    def _start(self):
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=_serve, args=(child, self.memory_limit), daemon=True)
        self.proc.start()
        child.close()
        self.conn = parent
        if not parent.poll(120):
            raise RuntimeError("fuzz worker did not start")
        assert parent.recv() == ("ready",)

    def _stop(self):
        if self.proc is not None:
            if self.proc.is_alive():
                self.proc.kill()
            self.proc.join(10)
            self.conn.close()
        self.proc = self.conn = None

    def run(self, name: str, **kwargs):
        if self.proc is None or not self.proc.is_alive():
            self._stop()
            self._start()
        try:
            self.conn.send((name, kwargs, self.timeout / 2))
        except (BrokenPipeError, OSError):
            self._stop()
            return ("died", "send failed")
        if not self.conn.poll(self.timeout):
            self._stop()
            return ("hang", self.timeout)
        try:
            return self.conn.recv()
        except (EOFError, OSError):
            self.proc.join(10)
            code = self.proc.exitcode
            self._stop()
            return ("died", code)

    def close(self):
        self._stop()


def describe(name: str, kwargs: dict) -> str:
    """A short, exact description of an example's input (arrays summarised)."""
    def fmt(v):
        if isinstance(v, np.ndarray):
            finite = v[np.isfinite(v)] if v.size else v
            return (f"array(shape={v.shape}, first={v.ravel()[:3].tolist()}, "
                    f"last={v.ravel()[-2:].tolist()}, "
                    f"range=[{finite.min() if finite.size else math.nan:.4g}, "
                    f"{finite.max() if finite.size else math.nan:.4g}], "
                    f"nonfinite={int((~np.isfinite(v)).sum())})")
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k!r}: {fmt(x)}" for k, x in v.items()) + "}"
        if isinstance(v, bytes):
            return f"<{len(v)} random bytes>"
        return repr(v)
    return f"{name}({', '.join(f'{k}={fmt(v)}' for k, v in kwargs.items())})"
