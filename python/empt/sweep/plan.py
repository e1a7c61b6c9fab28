"""Sweep descriptions: read one and resolve it into the core kernel's JSON (:class:`SweepPlan`).

Python resolves the conveniences of the file format (the base model, kind aliases,
``start/stop/num`` grids, ``median``, named operating conditions) and checks the shape of each
distribution and each path against the model, to name the parameter in the error. The core
(``empt._empt.SweepKernel``, ``empt_core::sweep``) validates the distributions' numbers, the
settings and every path again when :meth:`SweepPlan.kernel` builds it.
"""
from __future__ import annotations

import copy
import json
import math
import os
import re
from typing import Any, List, Mapping, Union

import numpy as np

from .. import _empt, _toml
from ..detect import TESTBED_MACHINE_HARMONICS
from ..errors import SweepDistributionError, SweepPathError, SweepSettingError
from ..model import METHODS, Model
from ..presets import PRESETS, testbed_document
from ..scenario import load_scenario

__all__ = ["load_sweep_spec", "SweepPlan"]


# A core error at the JSON path of a parameter's distribution (see SweepPlan.kernel), and the
# position in the JSON text that serde appends to its messages.
_DIST_FIELD = re.compile(r"parameters\[(\d+)\]\.dist\b")
_AT_JSON = re.compile(r" at line \d+ column \d+$")
_TOP_KEYS = ("base", "parameters", "runs", "replicates", "seed", "chunk_size", "simulation",
             "measurement", "detection", "report", "description")
_BASE_KEYS = ("preset", "condition", "speed_profile", "faults", "overrides", "scenario", "model")
_SIM_KEYS = ("duration", "fs", "settle", "method", "dt", "rtol")


def load_sweep_spec(spec: Union[str, os.PathLike, Mapping[str, Any]]) -> dict:
    """Read a sweep description: a ``.toml`` / ``.json`` path, or a dict (copied)."""
    if not isinstance(spec, (Mapping, str, os.PathLike)):
        raise SweepSettingError(f"a sweep description is a path or a dict, not "
                                f"{type(spec).__name__}", field="spec")
    if isinstance(spec, Mapping):
        doc = copy.deepcopy(dict(spec))
        doc.setdefault("_dir", os.getcwd())
        return doc
    path = os.fspath(spec)
    if not os.path.exists(path):
        raise SweepSettingError(f"no sweep description {path!r}", field="spec")
    with open(path, "rb") as fh:
        raw = fh.read()
    if path.endswith(".json"):
        try:
            doc = json.loads(raw.decode("utf-8"))
        except ValueError as exc:
            raise SweepSettingError(f"{path}: not valid JSON: {exc}", field="spec") from None
    else:
        try:
            doc = _toml.loads(raw.decode("utf-8"))
        except (_toml.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise SweepSettingError(f"{path}: {exc}", field="spec") from None
    if not isinstance(doc, dict):
        raise SweepSettingError(f"{path}: a sweep description is a table, not "
                                f"{type(doc).__name__}", field="spec")
    doc["_dir"] = os.path.dirname(os.path.abspath(path))
    return doc


def _dotted(path: str) -> str:
    """``stage2.faults[0].k`` -> ``stage2.faults.0.k`` (the form Model.with_overrides reads)."""
    return path.replace("[", ".").replace("]", "")


class SweepPlan:
    """A resolved sweep: the base model, the core kernel's description and the columns.

    Parameters
    ----------
    spec : path or dict
        A sweep description (see ``docs/sweeps.md``).

    Attributes
    ----------
    model : empt.Model
        The base model (preset + condition + faults + overrides, or a scenario / full model).
    kernel_spec : dict
        What the Rust kernel receives (JSON): ``base``, ``parameters``, ``runs``, ``seed``,
        ``simulation``, ``measurement``, ``detection``, ``report``.
    chunk_size : int
        Runs per chunk (the unit of a Parquet part, of a Dask task and of resuming).
    parameters : list of dict
        ``{"name", "path", "labels"}``; ``labels`` (strings) for a parameter whose values are
        not numbers (e.g. a named operating condition), else None.
    """

    def __init__(self, spec: Union[str, os.PathLike, Mapping[str, Any]]):
        doc = load_sweep_spec(spec)
        base_dir = doc.pop("_dir", os.getcwd())
        for key in doc:
            if key not in _TOP_KEYS:
                raise SweepSettingError(f"unknown sweep key {key!r}; allowed: {', '.join(_TOP_KEYS)}",
                                        field=key)
        self.document = doc
        self.model, self._conditions = _base_model(doc.get("base") or {}, base_dir)
        params = doc.get("parameters") or []
        if not isinstance(params, list):
            raise SweepSettingError("`parameters` must be a list of tables", field="parameters")
        self.parameters: List[dict] = []
        kernel_params = []
        grid = 1
        for i, p in enumerate(params):
            kp, info = self._parameter(p, i)
            kernel_params.append(kp)
            self.parameters.append(info)
            values = kp["dist"].get("values")
            if kp["dist"].get("kind") == "grid" and isinstance(values, list):
                grid *= len(values)
        self.grid_size = grid
        runs = doc.get("runs")
        reps = doc.get("replicates")
        if runs is None and reps is None:
            raise SweepSettingError("give `runs` (or `replicates` per grid point)", field="runs")
        if runs is not None and reps is not None:
            raise SweepSettingError("give `runs` or `replicates`, not both", field="runs")
        if runs is not None:
            n = _count(runs, "runs")
        else:
            n = _count(reps, "replicates") * grid
        self.runs = n
        seed = doc.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2 ** 64:
            raise SweepSettingError(f"seed must be an integer in [0, 2^64), not {seed!r}", field="seed")
        self.seed = seed
        cs = doc.get("chunk_size", 8)
        if not isinstance(cs, int) or isinstance(cs, bool) or cs < 1:
            raise SweepSettingError(f"chunk_size must be a positive integer, not {cs!r}",
                                    field="chunk_size")
        self.chunk_size = cs
        sim = dict(doc.get("simulation") or {})
        for key in sim:
            if key not in _SIM_KEYS:
                raise SweepSettingError(f"unknown simulation setting {key!r}; allowed: "
                                        f"{', '.join(_SIM_KEYS)}", field=f"simulation.{key}")
        for key in ("duration", "fs", "method", "dt", "rtol"):
            if key not in sim and key in self.model.simulation:
                sim[key] = self.model.simulation[key]
        for key in ("duration", "fs"):
            if key not in sim:
                raise SweepSettingError(f"simulation.{key} is required", field=f"simulation.{key}")
        sim = {k: v for k, v in sim.items() if v is not None}
        for key in ("measurement", "detection", "report"):
            if not isinstance(doc.get(key) or {}, Mapping):
                raise SweepSettingError(f"[{key}] must be a table", field=key, allowed="a table")
        det = dict(doc.get("detection") or {})
        varied = {str(p.get("path")) for p in params if isinstance(p, Mapping)}
        _check_settings(sim, dict(doc.get("measurement") or {}), det, varied)
        if det.get("machine_harmonics") == "testbed":
            det["machine_harmonics"] = [float(h) for h in TESTBED_MACHINE_HARMONICS]
        self.kernel_spec = {
            "base": self.model.spec,
            "parameters": kernel_params,
            "runs": self.runs,
            "seed": self.seed,
            "simulation": sim,
            "measurement": dict(doc.get("measurement") or {}),
            "detection": det,
            "report": dict(doc.get("report") or {}),
        }
        self._kernel = None
        self.kernel()  # the core validates the description now, before anything runs

    def _parameter(self, p: Any, i: int):
        where = f"parameters[{i}]"
        if not isinstance(p, Mapping):
            raise SweepDistributionError(f"{where} must be a table", field=where)
        p = dict(p)
        path = p.pop("path", None)
        name = p.pop("name", None) or path
        if not isinstance(path, str) or not path:
            raise SweepPathError(f"{where} needs a `path`", field=where)
        if not isinstance(name, str):
            raise SweepPathError(f"{where}.name must be a string, not {name!r}", field=where)
        integer = bool(p.pop("integer", False))
        kind = p.pop("kind", None)
        if kind is None:
            kind = ("fixed" if "value" in p else "grid" if "values" in p or "num" in p else None)
        kind = {"lognormal": "log_normal", "gaussian": "normal", "constant": "fixed"}.get(kind, kind)
        if kind == "grid" and "values" not in p and {"start", "stop", "num"} <= set(p):
            start, stop = (_finite(p.pop(k), f"{name}.{k}", SweepDistributionError, name)
                           for k in ("start", "stop"))
            num = p.pop("num")
            if not _is_real(num) or not math.isfinite(float(num)) or float(num) != int(num) \
                    or not 1 <= int(num) <= 10 ** 6:
                raise SweepDistributionError(
                    f"parameter {name!r}: num = {num!r}; allowed an integer in 1..1e6",
                    field=name, allowed="1..1e6")
            p["values"] = [float(v) for v in np.linspace(start, stop, int(num))]
        if kind == "log_normal" and "median" in p and "mu" not in p:
            median = p.pop("median")
            if not _is_real(median) or not math.isfinite(median) or median <= 0:
                raise SweepDistributionError(
                    f"parameter {name!r}: median = {median!r}; allowed a finite number > 0",
                    field=name, allowed="> 0")
            p["mu"] = math.log(median)
        # The core checks the distribution (kind, fields, numbers); see SweepPlan.kernel().
        dist = {"kind": kind, **p}
        labels = None
        kernel = {"name": name, "path": path, "dist": dist, "integer": integer}
        if path in ("condition", "base.condition"):
            # A named operating condition: each value becomes its set of overrides.
            if self._conditions is None:
                raise SweepPathError("`condition` can vary only with a preset (or scenario) base "
                                     "that defines conditions", field=path)
            values = dist.get("values", [dist.get("value")])
            labels, bundles = [], []
            for v in values:
                key = {"1": "I", "2": "II", "3": "III"}.get(str(v), str(v).upper())
                if key not in self._conditions:
                    raise SweepPathError(f"unknown condition {v!r}; conditions are "
                                         f"{', '.join(self._conditions)}", field=path)
                labels.append(key)
                bundles.append({_dotted(k): val for k, val in self._conditions[key].items()})
            if kind == "fixed":
                dist = {"kind": "fixed", "value": bundles[0]}
            elif kind in ("grid", "choice"):
                dist = {**dist, "values": bundles}
            else:
                raise SweepDistributionError("`condition` takes fixed, grid or choice", field=name)
            kernel = {"name": name, "path": None, "dist": dist, "integer": False}
        vals = dist.get("values") if kind != "fixed" else [dist.get("value")]
        if labels is None and kind in ("grid", "choice", "fixed") and isinstance(vals, list):
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
                labels = [v if isinstance(v, str) else json.dumps(v, sort_keys=True) for v in vals]
        return kernel, {"name": name, "path": path, "labels": labels}

    @property
    def kernel_json(self) -> str:
        return json.dumps(self.kernel_spec, sort_keys=True)

    def kernel(self):
        """The core's validated ``SweepKernel`` (raises the Sweep*Error of a bad description).

        The core reports a malformed distribution (unknown kind, a missing or unknown field, a
        value of the wrong type) as a setting at its JSON path, ``parameters[i].dist``; it is
        raised here as the :class:`SweepDistributionError` of parameter ``i``'s name.
        """
        if self._kernel is None:
            try:
                self._kernel = _empt.SweepKernel(self.kernel_json)
            except SweepSettingError as exc:
                m = _DIST_FIELD.match(str(getattr(exc, "field", "")))
                if m is None or int(m.group(1)) >= len(self.parameters):
                    raise
                name = self.parameters[int(m.group(1))]["name"]
                detail = _AT_JSON.sub("", str(getattr(exc, "detail", exc)))
                raise SweepDistributionError(f"parameter {name!r}: {detail}", field=name,
                                             detail=detail) from None
        return self._kernel

    def chunks(self) -> List[range]:
        cs = self.chunk_size
        return [range(s, min(s + cs, self.runs)) for s in range(0, self.runs, cs)]


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def _finite(x: Any, field: str, cls=SweepSettingError, report_field=None) -> float:
    if not _is_real(x) or not math.isfinite(float(x)):
        raise cls(f"{field} = {x!r}; allowed a finite number", field=report_field or field,
                  allowed="finite")
    return float(x)


def _count(x: Any, field: str) -> int:
    """A positive whole number (``runs``, ``replicates``); 6.0 is 6, 1.5 and "ten" are refused."""
    if not _is_real(x) or not math.isfinite(float(x)) or float(x) != int(x) or int(x) < 1:
        raise SweepSettingError(f"{field} = {x!r}; allowed a positive integer", field=field,
                                allowed="integer >= 1")
    return int(x)


def _setting(field: str, value: Any, test, allowed: str) -> None:
    if not test(value):
        raise SweepSettingError(f"{field} = {value!r}; allowed {allowed}", field=field,
                                value=repr(value), allowed=allowed)


def _check_settings(sim: dict, meas: dict, det: dict, varied: set) -> None:
    """Refuse, before anything runs, the settings that would fail every run (the core would
    report each run as an error row after simulating it). A setting a parameter varies
    (``detection.band_hz``) is left to the runs."""
    pos = lambda v: _is_real(v) and math.isfinite(float(v)) and float(v) > 0  # noqa: E731
    nonneg = lambda v: _is_real(v) and math.isfinite(float(v)) and float(v) >= 0  # noqa: E731
    nat = lambda lo: (lambda v: isinstance(v, (int, np.integer)) and not isinstance(v, bool)  # noqa: E731
                      and v >= lo)

    def check(section, table, key, test, allowed):
        path = f"{section}.{key}"
        if key in table and path not in varied:
            _setting(path, table[key], test, allowed)

    check("simulation", sim, "duration", pos, "a finite number > 0 (s)")
    check("simulation", sim, "fs", lambda v: pos(v) and float(v) <= 1e8, "0 < fs <= 1e8 (Hz)")
    check("simulation", sim, "settle", nonneg, "a finite number >= 0 (s)")
    check("simulation", sim, "dt", pos, "a finite number > 0 (s)")
    check("simulation", sim, "rtol", pos, "a finite number > 0")
    check("simulation", sim, "method", lambda v: v in METHODS, ", ".join(repr(m) for m in METHODS))
    check("measurement", meas, "current", lambda v: v in ("abc", "dq"), "'abc' or 'dq'")
    check("measurement", meas, "angle", lambda v: v in ("encoder", "theta"),
          "'encoder' or 'theta'")
    check("measurement", meas, "snr_db", lambda v: _is_real(v) and math.isfinite(float(v)),
          "a finite number (dB)")
    check("measurement", meas, "adc_bits", lambda v: nat(1)(v) and v <= 32, "an integer 1..32")
    check("measurement", meas, "adc_full_scale", pos, "a finite number > 0 (A)")
    if ("adc_bits" in meas) != ("adc_full_scale" in meas) and not varied & {
            "measurement.adc_bits", "measurement.adc_full_scale"}:
        raise SweepSettingError("measurement.adc_bits and measurement.adc_full_scale go "
                                "together: give both or neither", field="measurement.adc_bits",
                                allowed="both or neither")
    fs = sim.get("fs")
    nyquist = float(fs) / 2 if pos(fs) and "simulation.fs" not in varied else None
    for key in ("band_hz", "comb_band_hz"):
        band = det.get(key, [400.0, 500.0] if key == "band_hz" else None)
        path = f"detection.{key}"
        if band is None or path in varied:
            continue
        ok = (isinstance(band, (list, tuple)) and len(band) == 2 and all(nonneg(b) for b in band)
              and float(band[0]) < float(band[1]))
        _setting(path, band, lambda _: ok, "[lo, hi] with 0 <= lo < hi (Hz)")
        if nyquist is not None and float(band[1]) > nyquist:
            raise SweepSettingError(
                f"{path} = {list(band)!r} reaches above the Nyquist frequency {nyquist:g} Hz of "
                f"simulation.fs = {fs!r}; allowed hi <= fs / 2", field=path, value=repr(band),
                allowed=f"hi <= {nyquist:g} Hz")
    check("detection", det, "n_mesh_harmonics", lambda v: nat(1)(v) and v <= 1000,
          "an integer 1..1000")
    check("detection", det, "n_sidebands", lambda v: nat(0)(v) and v <= 1000,
          "an integer 0..1000")
    check("detection", det, "zero_width", lambda v: nat(0)(v) and v <= 10 ** 6,
          "an integer 0..1e6")
    check("detection", det, "component", lambda v: v in ("q", "d", "magnitude"),
          "'q', 'd' or 'magnitude'")
    mh = det.get("machine_harmonics")
    if mh is not None and "detection.machine_harmonics" not in varied:
        _setting("detection.machine_harmonics", mh,
                 lambda v: v == "testbed" or (isinstance(v, list) and all(nonneg(h) for h in v)),
                 "'testbed' or a list of orders >= 0")


def _base_model(base: Mapping[str, Any], base_dir: str):
    """(Model, conditions or None) from the ``[base]`` table."""
    if not isinstance(base, Mapping):
        raise SweepSettingError(f"[base] must be a table, not {base!r}", field="base",
                                allowed="a table")
    for key, want, allowed in (("preset", str, "a preset name"), ("scenario", str, "a path"),
                               ("model", Mapping, "a model description table"),
                               ("condition", (str, int), "a condition name (I, II, III)"),
                               ("speed_profile", str, "a speed profile name"),
                               ("faults", list, "a list of fault tables"),
                               ("overrides", Mapping, "a table of path = value")):
        if key in base and (not isinstance(base[key], want) or isinstance(base[key], bool)):
            raise SweepSettingError(f"base.{key} = {base[key]!r}; allowed {allowed}",
                                    field=f"base.{key}", allowed=allowed)
    for key in base:
        if key not in _BASE_KEYS:
            raise SweepSettingError(f"unknown base key {key!r}; allowed: {', '.join(_BASE_KEYS)}",
                                    field=f"base.{key}")
    given = [k for k in ("preset", "scenario", "model") if k in base]
    if len(given) > 1:
        raise SweepSettingError(f"give one of base.preset, base.scenario, base.model, not {given}",
                                field="base")
    conditions = None
    if "model" in base:
        model = Model(base["model"])
    elif "scenario" in base:
        path = base["scenario"]
        if not os.path.isabs(path):
            path = os.path.join(base_dir, path)
        model = load_scenario(path)
    else:
        preset = base.get("preset", "testbed")
        if preset not in PRESETS:
            raise SweepSettingError(f"unknown preset {preset!r}; presets are {', '.join(PRESETS)}",
                                    field="base.preset")
        kw = {}
        if "condition" in base:
            kw["condition"] = base["condition"]
        if "speed_profile" in base:
            kw["speed_profile"] = base["speed_profile"]
        model = PRESETS[preset](**kw)
        if preset == "testbed":
            conditions = testbed_document().get("conditions", {})
    if base.get("faults"):
        model = model.with_faults(base["faults"])
    if base.get("overrides"):
        model = model.with_overrides(dict(base["overrides"]))
    return model, conditions
