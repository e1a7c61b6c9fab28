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
from ..model import Model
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
        doc = json.loads(raw.decode("utf-8"))
    else:
        try:
            doc = _toml.loads(raw.decode("utf-8"))
        except _toml.TOMLDecodeError as exc:
            raise SweepSettingError(f"{path}: {exc}", field="spec") from None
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
        n = int(runs) if runs is not None else int(reps) * grid
        if n < 1 or (runs is not None and float(runs) != n):
            raise SweepSettingError(f"runs must be a positive integer, not {runs!r}", field="runs")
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
        det = dict(doc.get("detection") or {})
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
        integer = bool(p.pop("integer", False))
        kind = p.pop("kind", None)
        if kind is None:
            kind = ("fixed" if "value" in p else "grid" if "values" in p or "num" in p else None)
        kind = {"lognormal": "log_normal", "gaussian": "normal", "constant": "fixed"}.get(kind, kind)
        if kind == "grid" and "values" not in p and {"start", "stop", "num"} <= set(p):
            p["values"] = [float(v) for v in np.linspace(p.pop("start"), p.pop("stop"), int(p.pop("num")))]
        if kind == "log_normal" and "median" in p and "mu" not in p:
            p["mu"] = math.log(p.pop("median"))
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


def _base_model(base: Mapping[str, Any], base_dir: str):
    """(Model, conditions or None) from the ``[base]`` table."""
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
