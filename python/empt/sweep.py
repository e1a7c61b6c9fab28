"""Monte Carlo fault sweeps: many runs of one power-train with sampled parameters.

A sweep description (a TOML/JSON file or a dict) names a base scenario, the parameters to vary
(paths into the model description or the measurement settings, each with a distribution), the
number of runs, one master seed and the per-run simulation / measurement / detection settings.
Every run executes in the Rust core (``empt_core::sweep``): apply the samples, build, simulate,
add seeded noise, run the resonance-residual pipeline, report a row. Python only resolves the
description, schedules chunks of runs (a local rayon pool or Dask), writes the Parquet dataset
and analyses it (ROC curves). See ``docs/sweeps.md``.

>>> table = empt.sweep("examples/annulus_crack_sweep.toml", "crack-sweep/")   # doctest: +SKIP
>>> curve = empt.roc(table, "fi", "crack_depth")                              # doctest: +SKIP
>>> curve.auc, curve.threshold_at(0.05)                                       # doctest: +SKIP
"""
from __future__ import annotations

import copy
import glob
import json
import math
import os
import sys
import time
from typing import Any, Callable, Dict, Iterable, List, Mapping, NamedTuple, Optional, Sequence, Union

import numpy as np

from .errors import EmptError, ScenarioError, UnknownComponentError

__all__ = ["sweep", "roc", "read_sweep", "load_sweep_spec", "SweepPlan", "RocCurve",
           "OperatingPoint", "auc_by", "plot_roc", "plot_auc_versus", "add_sweep_command",
           "SweepError", "SweepPathError", "SweepDistributionError", "SweepSettingError",
           "RocError"]

_META = "_sweep.json"
_FORMAT = 1


# --- errors (subclasses of ScenarioError, hence EmptError and ValueError)
class SweepError(ScenarioError):
    """A sweep description is wrong; ``.field`` names the path, parameter or setting."""


class SweepPathError(SweepError):
    """A parameter path addresses nothing in the model or the settings (``.field`` = path)."""


class SweepDistributionError(SweepError):
    """A parameter's distribution is malformed (``.field`` = parameter name)."""


class SweepSettingError(SweepError):
    """A sweep setting is wrong (``.field`` = the setting), or ``out`` holds another sweep."""


class RocError(EmptError, ValueError):
    """An ROC curve cannot be computed (no positives, no negatives, unknown column)."""


# --- description
_DIST_FIELDS = {
    "fixed": ("value",),
    "grid": ("values",),
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "log_normal": ("mu", "sigma"),
    "choice": ("values", "weights"),
}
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
        from .scenario import _toml

        try:
            doc = _toml.loads(raw.decode("utf-8"))
        except _toml.TOMLDecodeError as exc:
            raise SweepSettingError(f"{path}: {exc}", field="spec") from None
    doc["_dir"] = os.path.dirname(os.path.abspath(path))
    return doc


def _dotted(path: str) -> str:
    """``stage2.faults[0].k`` -> ``stage2.faults.0.k`` (the form Model.with_overrides reads)."""
    return path.replace("[", ".").replace("]", "")


def _representative(dist: dict):
    kind = dist["kind"]
    if kind == "fixed":
        return [dist["value"]]
    if kind in ("grid", "choice"):
        return list(dist["values"])
    if kind == "uniform":
        return [0.5 * (dist["low"] + dist["high"])]
    if kind == "normal":
        return [dist["mean"]]
    return [math.exp(dist["mu"])]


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
            if kp["dist"]["kind"] == "grid":
                grid *= len(kp["dist"]["values"])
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
            from .detect import TESTBED_MACHINE_HARMONICS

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
        if kind not in _DIST_FIELDS:
            raise SweepDistributionError(
                f"parameter {name!r}: kind {kind!r} is not one of {', '.join(_DIST_FIELDS)}",
                field=name)
        if kind == "grid" and "values" not in p and {"start", "stop", "num"} <= set(p):
            p["values"] = [float(v) for v in np.linspace(p.pop("start"), p.pop("stop"), int(p.pop("num")))]
        if kind == "log_normal" and "median" in p and "mu" not in p:
            p["mu"] = math.log(p.pop("median"))
        allowed = _DIST_FIELDS[kind]
        for key in p:
            if key not in allowed:
                raise SweepDistributionError(
                    f"parameter {name!r}: {kind} takes {', '.join(allowed)}, not {key!r}", field=name)
        for key in allowed:
            if key not in p and key != "weights":
                raise SweepDistributionError(f"parameter {name!r}: {kind} needs `{key}`", field=name)
        for key in ("low", "high", "mean", "std", "mu", "sigma"):
            if key in p and (not isinstance(p[key], (int, float)) or isinstance(p[key], bool)):
                raise SweepDistributionError(f"parameter {name!r}: `{key}` must be a number",
                                             field=name)
        dist = {"kind": kind, **p}
        if kind in ("grid", "choice") and (not isinstance(p["values"], list) or not p["values"]):
            raise SweepDistributionError(f"parameter {name!r}: `values` must be a non-empty list",
                                         field=name)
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
        elif not (path.startswith("measurement.") or path.startswith("detection.")):
            for rep in _representative(dist):
                try:
                    self.model.with_overrides({_dotted(path): rep})
                except (ScenarioError, UnknownComponentError) as exc:
                    raise SweepPathError(f"parameter path {path!r}: {exc}", field=path,
                                         detail=str(exc)) from None
        if labels is None and kind in ("grid", "choice", "fixed"):
            vals = dist["values"] if kind != "fixed" else [dist["value"]]
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
                labels = [v if isinstance(v, str) else json.dumps(v, sort_keys=True) for v in vals]
        return kernel, {"name": name, "path": path, "labels": labels}

    @property
    def kernel_json(self) -> str:
        return json.dumps(self.kernel_spec, sort_keys=True)

    def kernel(self):
        """The core's validated ``SweepKernel`` (raises the Sweep*Error of a bad description)."""
        if self._kernel is None:
            from . import _empt

            self._kernel = _empt.SweepKernel(self.kernel_json)
        return self._kernel

    def chunks(self) -> List[range]:
        cs = self.chunk_size
        return [range(s, min(s + cs, self.runs)) for s in range(0, self.runs, cs)]


def _base_model(base: Mapping[str, Any], base_dir: str):
    """(Model, conditions or None) from the ``[base]`` table."""
    from .model import Model
    from .presets import PRESETS, testbed_document
    from .scenario import apply_variants, load_scenario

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


# --- results
def _arrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - optional dependency
        raise ImportError("empt.sweep writes Parquet with pyarrow: pip install pyarrow "
                          "(or empt[parquet])") from exc
    return pa, pq


def _chunk_table(plan_info: dict, cols: dict):
    """An Arrow table from the kernel's column arrays."""
    pa, _ = _arrow()
    n = len(cols["run"])
    arrays, names = [pa.array(np.asarray(cols["run"], dtype=np.int64)),
                     pa.array(np.asarray(cols["seed"], dtype=np.uint64))], ["run", "seed"]
    values, choices = np.asarray(cols["values"]), np.asarray(cols["choices"])
    for k, p in enumerate(plan_info["parameters"]):
        names.append(p["name"])
        if p["labels"] is not None:
            labels = p["labels"]
            arrays.append(pa.array([labels[c] if 0 <= c < len(labels) else None
                                    for c in choices[:, k].tolist()], type=pa.string()))
        else:
            arrays.append(pa.array(values[:, k] if n else np.zeros(0)))
    ind = np.asarray(cols["indicators"])
    for k, name in enumerate(plan_info["indicators"]):
        names.append(name)
        arrays.append(pa.array(ind[:, k] if n else np.zeros(0)))
    for key in ("status", "error_type", "error_message"):
        names.append(key)
        arrays.append(pa.array(list(cols[key]), type=pa.string()))
    names.append("wall_time")
    arrays.append(pa.array(np.asarray(cols["wall_time"], dtype=np.float64)))
    meta = {b"empt.sweep": json.dumps({k: plan_info[k] for k in ("parameters", "indicators")})}
    return pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(meta)


def _part_name(chunk: int) -> str:
    return f"part-{chunk:06d}.parquet"


def _write_part(out: str, chunk: int, table) -> None:
    """Write one chunk atomically: a hidden temp file, then os.replace."""
    _, pq = _arrow()
    final = os.path.join(out, _part_name(chunk))
    tmp = os.path.join(out, f".{_part_name(chunk)}.tmp-{os.getpid()}")
    pq.write_table(table, tmp)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, final)


def read_sweep(out: Union[str, os.PathLike]):
    """The results of a sweep directory as one pyarrow Table, sorted by run index.

    ``table.to_pandas()`` gives a DataFrame where pandas is installed.
    """
    pa, pq = _arrow()
    out = os.fspath(out)
    files = sorted(glob.glob(os.path.join(out, "part-*.parquet")))
    if not files:
        raise SweepSettingError(f"{out!r} holds no sweep results", field="out")
    tables = [pq.read_table(f) for f in files]
    table = pa.concat_tables(tables)
    meta = tables[0].schema.metadata
    order = np.argsort(np.asarray(table.column("run").to_numpy()), kind="stable")
    return table.take(pa.array(order)).replace_schema_metadata(meta)


class _Progress:
    """A text progress bar on stderr: runs done, rate, ETA."""

    def __init__(self, total: int, done: int, enabled: Union[bool, Callable, None]):
        self.total, self.start_done, self.done = total, done, done
        self.t0 = time.monotonic()
        self.last = 0.0
        self.callback = enabled if callable(enabled) else None
        self.enabled = bool(enabled) and self.callback is None
        self.stream = sys.stderr

    def update(self, done: int, force: bool = False) -> None:
        self.done = done
        if self.callback is not None:
            self.callback(done, self.total)
            return
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self.last < 0.25:
            return
        self.last = now
        el = now - self.t0
        ran = done - self.start_done
        rate = ran / el if el > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("nan")
        width = 30
        fill = int(width * done / self.total) if self.total else width
        self.stream.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{self.total} runs "
                          f"{rate:6.2f} runs/s  elapsed {_hms(el)}  ETA {_hms(eta)} ")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.update(self.done, force=True)
            self.stream.write("\n")
            self.stream.flush()


def _hms(s: float) -> str:
    if not math.isfinite(s):
        return "--:--"
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


def _dask_chunk(kernel_json: str, indices: List[int]) -> dict:
    """A Dask task: one chunk of runs by the Rust kernel, in the worker's process."""
    from . import _empt

    return _empt.SweepKernel(kernel_json).run_chunk(list(indices), 1)


def sweep(spec: Union[str, os.PathLike, Mapping[str, Any], SweepPlan], out: Union[str, os.PathLike], *,
          workers: Optional[int] = None, backend: str = "local", scheduler: Any = None,
          resume: bool = False, progress: Union[bool, Callable[[int, int], None], None] = True):
    """Run a Monte Carlo sweep and write its results to a Parquet dataset.

    Parameters
    ----------
    spec : path, dict or SweepPlan
        The sweep description (``docs/sweeps.md``).
    out : path
        Output directory: ``part-NNNNNN.parquet`` (one per chunk of runs, written atomically)
        and ``_sweep.json`` (the resolved description).
    workers : int, optional
        Local: threads of the rayon pool (default: all cores). Dask with no ``scheduler``:
        workers of the in-process ``LocalCluster`` (default 2). Ignored with a scheduler.
    backend : {"local", "dask"}
        ``"local"`` runs in this process, GIL released. ``"dask"`` sends one task per chunk to
        ``scheduler`` (an address, or a ``distributed.Client``) or to an in-process
        ``LocalCluster(processes=False)``; the workers need empt installed.
    resume : bool
        Continue a sweep in ``out``: chunks already written are kept and not run again.
    progress : bool or callable
        A bar on stderr (runs done, rate, ETA), or ``callable(done, total)``.

    Returns
    -------
    pyarrow.Table
        One row per run, sorted by run index: ``run``, ``seed``, one column per parameter, the
        indicators (``fi``, ``fi_existing``, ...), ``status`` (``"ok"``/``"error"``),
        ``error_type``, ``error_message``, ``wall_time``. ``.to_pandas()`` for a DataFrame.

    Raises
    ------
    SweepPathError, SweepDistributionError, SweepSettingError
        A bad description (before anything runs), or ``out`` holding a different sweep.
    """
    plan = spec if isinstance(spec, SweepPlan) else SweepPlan(spec)
    kernel = plan.kernel()
    info = {"parameters": plan.parameters, "indicators": list(kernel.indicator_names)}
    out = os.fspath(out)
    os.makedirs(out, exist_ok=True)
    meta = {"format": _FORMAT, "chunk_size": plan.chunk_size, "kernel": plan.kernel_spec,
            "parameters": plan.parameters, "indicators": info["indicators"]}
    meta_path = os.path.join(out, _META)
    existing = sorted(glob.glob(os.path.join(out, "part-*.parquet")))
    if os.path.exists(meta_path):
        with open(meta_path, encoding="utf-8") as fh:
            old = json.load(fh)
        same = json.dumps(old, sort_keys=True) == json.dumps(meta, sort_keys=True)
        if not same:
            raise SweepSettingError(f"{out!r} holds a different sweep; choose another directory",
                                    field="out")
    if existing and not resume:
        raise SweepSettingError(f"{out!r} already holds sweep results; pass resume=True "
                                f"(--resume) to continue it, or choose another directory",
                                field="out")
    if not os.path.exists(meta_path):
        tmp = meta_path + f".tmp-{os.getpid()}"
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(meta, fh, indent=1, sort_keys=True)
        os.replace(tmp, meta_path)
    for stale in glob.glob(os.path.join(out, ".part-*.tmp-*")):
        os.remove(stale)
    chunks = plan.chunks()
    done = {int(os.path.basename(f)[5:11]) for f in existing}
    pending = [c for c in range(len(chunks)) if c not in done]
    runs_done = sum(len(chunks[c]) for c in done)
    bar = _Progress(plan.runs, runs_done, progress)
    try:
        if backend == "local":
            _run_local(kernel, chunks, pending, out, info, workers, bar)
        elif backend == "dask":
            _run_dask(plan.kernel_json, chunks, pending, out, info, workers, scheduler, bar)
        else:
            raise SweepSettingError(f"backend {backend!r}: allowed 'local', 'dask'",
                                    field="backend")
    finally:
        bar.close()
    return read_sweep(out)


def _run_local(kernel, chunks, pending, out, info, workers, bar) -> None:
    if not pending:
        return
    workers = int(workers or os.cpu_count() or 1)
    job = kernel.start([list(chunks[c]) for c in pending], workers)
    base_done = bar.done
    try:
        while True:
            running = job.wait(0.25)
            for k, cols in job.take_finished():
                _write_part(out, pending[k], _chunk_table(info, cols))
            bar.update(base_done + job.progress()[0])
            if not running:
                for k, cols in job.take_finished():
                    _write_part(out, pending[k], _chunk_table(info, cols))
                break
    except BaseException:
        job.cancel()
        job.join()
        for k, cols in job.take_finished():
            _write_part(out, pending[k], _chunk_table(info, cols))
        raise


def _run_dask(kernel_json, chunks, pending, out, info, workers, scheduler, bar) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - optional dependency
        raise ImportError("backend='dask' needs dask.distributed: pip install 'dask[distributed]'") from exc
    if not pending:
        return
    own = []
    if scheduler is None:
        cluster = LocalCluster(n_workers=int(workers or 2), threads_per_worker=1, processes=False,
                               dashboard_address=None)
        client = Client(cluster)
        own = [client, cluster]
    elif isinstance(scheduler, Client):
        client = scheduler
    else:
        client = Client(scheduler)
        own = [client]
    try:
        token = f"{abs(hash(kernel_json)):x}"
        futures = {}
        for c in pending:
            f = client.submit(_dask_chunk, kernel_json, list(chunks[c]), pure=False,
                              key=f"empt-sweep-{token}-{c}-{time.monotonic_ns()}")
            futures[f] = c
        done = bar.done
        try:
            for f in as_completed(list(futures)):
                cols = f.result()
                c = futures[f]
                _write_part(out, c, _chunk_table(info, cols))
                done += len(chunks[c])
                bar.update(done)
        except BaseException:
            client.cancel(list(futures))
            raise
    finally:
        for obj in own:
            obj.close()


# --- analysis
def _columns(table) -> Callable[[str], np.ndarray]:
    """Column getter for a pyarrow Table, a pandas DataFrame or a dict of arrays."""
    def get(name: str) -> np.ndarray:
        try:
            if hasattr(table, "column_names"):  # pyarrow
                if name not in table.column_names:
                    raise KeyError(name)
                col = table.column(name)
                return np.asarray(col.to_numpy(zero_copy_only=False))
            return np.asarray(table[name])
        except KeyError:
            names = list(getattr(table, "column_names", None) or list(table.keys()))
            raise RocError(f"no column {name!r}; columns: {', '.join(map(str, names))}",
                           field=name) from None
    return get


def _labels(get, n: int, label, positive) -> np.ndarray:
    if isinstance(label, str):
        lab = get(label)
    else:
        lab = np.asarray(label)
        if lab.shape != (n,):
            raise RocError(f"label has shape {lab.shape}, expected ({n},)", field="label")
    if positive is not None:
        return np.asarray([bool(positive(v)) for v in lab.tolist()])
    if lab.dtype == bool:
        return lab
    if lab.dtype.kind in "iuf":
        return np.nan_to_num(lab.astype(float), nan=0.0) > 0
    raise RocError("a non-numeric label needs positive=callable", field="label")


class OperatingPoint(NamedTuple):
    """A detector threshold and its rates (alarm when the indicator >= threshold)."""

    threshold: float
    tpr: float
    fpr: float


class RocCurve:
    """An ROC curve: ``fpr``, ``tpr`` and ``thresholds`` (alarm when indicator >= threshold,
    decreasing from +inf), and its ``auc``. Unpacks as ``fpr, tpr, thresholds = curve``."""

    def __init__(self, fpr, tpr, thresholds, auc, *, indicator="", n_positive=0, n_negative=0):
        self.fpr, self.tpr, self.thresholds = fpr, tpr, thresholds
        self.auc = float(auc)
        self.indicator, self.n_positive, self.n_negative = indicator, n_positive, n_negative

    def __iter__(self):
        return iter((self.fpr, self.tpr, self.thresholds))

    def __repr__(self) -> str:
        return (f"RocCurve({self.indicator!r}, auc={self.auc:.4f}, positives={self.n_positive}, "
                f"negatives={self.n_negative})")

    def threshold_at(self, false_alarm_rate: float) -> OperatingPoint:
        """The lowest threshold whose false-alarm rate is at most ``false_alarm_rate`` (the
        most sensitive detector within that rate)."""
        ok = np.nonzero(self.fpr <= false_alarm_rate + 1e-12)[0]
        k = int(ok[-1])
        return OperatingPoint(float(self.thresholds[k]), float(self.tpr[k]), float(self.fpr[k]))

    def plot(self, ax=None, **kw):
        """Draw the curve (matplotlib, imported here); returns the axes."""
        if ax is None:
            import matplotlib.pyplot as plt

            ax = plt.figure().add_subplot()
        ax.plot(self.fpr, self.tpr, drawstyle="steps-post",
                label=kw.pop("label", f"{self.indicator} (AUC {self.auc:.3f})"), **kw)
        ax.plot([0, 1], [0, 1], color="0.7", lw=0.8, ls=":")
        ax.set_xlabel("false-alarm rate")
        ax.set_ylabel("detection rate")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.legend(loc="lower right")
        return ax


def roc(table, indicator: str, label, *, positive: Optional[Callable[[Any], bool]] = None,
        mask=None) -> RocCurve:
    """ROC curve of an indicator for a binary label (e.g. faulty vs healthy).

    Parameters
    ----------
    table : pyarrow.Table, pandas.DataFrame or dict of arrays
        A sweep's results. Rows whose ``status`` is not ``"ok"`` or whose indicator is not
        finite are left out.
    indicator : str
        Column of scores; a larger value means "more faulty".
    label : str or array of bool
        Column (positive where > 0, e.g. the crack depth, or True) or the labels themselves.
    positive : callable, optional
        Maps a label value to True (faulty) / False.
    mask : array of bool, optional
        Restrict to these rows.

    Returns
    -------
    RocCurve
        ``fpr``, ``tpr``, ``thresholds`` (the first +inf: no alarm), ``auc`` (trapezoidal, ties
        counted half, = the Mann-Whitney probability that a positive outscores a negative).
    """
    get = _columns(table)
    score = get(indicator).astype(float)
    n = score.size
    pos = _labels(get, n, label, positive)
    keep = np.isfinite(score)
    try:
        status = get("status")
        keep &= status == "ok"
    except RocError:
        pass
    if mask is not None:
        keep &= np.asarray(mask, dtype=bool)
    score, pos = score[keep], pos[keep]
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if n_pos == 0 or n_neg == 0:
        raise RocError(f"ROC of {indicator!r} needs positives and negatives; got {n_pos} "
                       f"positive and {n_neg} negative runs", field=indicator)
    order = np.argsort(-score, kind="mergesort")
    s, p = score[order], pos[order]
    distinct = np.nonzero(np.diff(s))[0]
    last = np.r_[distinct, s.size - 1]
    tp = np.cumsum(p)[last]
    fp = np.cumsum(~p)[last]
    tpr = np.r_[0.0, tp / n_pos]
    fpr = np.r_[0.0, fp / n_neg]
    thresholds = np.r_[np.inf, s[last]]
    auc = float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2))
    return RocCurve(fpr, tpr, thresholds, auc, indicator=indicator, n_positive=n_pos,
                    n_negative=n_neg)


def auc_by(table, by: str, label, indicators: Sequence[str] = ("fi", "fi_existing"), *,
           positive=None) -> dict:
    """AUC of each indicator for each value of column ``by``.

    If ``by`` is the label column (fault severity), each severity's runs are the positives
    against every negative run; otherwise (speed, condition, SNR level) positives and negatives
    are both taken within the group. Returns ``{"by": values, indicator: aucs, ...}``.
    """
    get = _columns(table)
    key = get(by)
    n = key.size
    pos = _labels(get, n, label, positive)
    values = sorted(set(key.tolist()), key=lambda v: (isinstance(v, str), v))
    result: Dict[str, list] = {"by": [], **{i: [] for i in indicators}}
    same = isinstance(label, str) and label == by
    for v in values:
        group = key == v
        if same:
            if not pos[group].any():
                continue
            mask = group | ~pos
        else:
            mask = group
        result["by"].append(v)
        for ind in indicators:
            try:
                result[ind].append(roc(table, ind, pos, mask=mask).auc)
            except RocError:
                result[ind].append(float("nan"))
    return result


def plot_roc(table, label, indicators: Sequence[str] = ("fi", "fi_existing"), *, ax=None,
             positive=None, mask=None):
    """ROC curves of several indicators (proposed FI vs existing) on one axes."""
    for ind in indicators:
        ax = roc(table, ind, label, positive=positive, mask=mask).plot(ax=ax)
    ax.set_title("ROC: " + " vs ".join(indicators))
    return ax


def plot_auc_versus(table, by: str, label, indicators: Sequence[str] = ("fi", "fi_existing"), *,
                    ax=None, positive=None):
    """AUC of each indicator against column ``by`` (fault severity, speed, SNR, condition)."""
    res = auc_by(table, by, label, indicators, positive=positive)
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.figure().add_subplot()
    xs = res["by"]
    numeric = all(isinstance(x, (int, float, np.floating, np.integer)) for x in xs)
    pos = xs if numeric else list(range(len(xs)))
    for ind in indicators:
        ax.plot(pos, res[ind], marker="o", label=ind)
    if not numeric:
        ax.set_xticks(pos)
        ax.set_xticklabels([str(x) for x in xs])
    ax.set_xlabel(by)
    ax.set_ylabel("AUC")
    ax.set_ylim(0.4, 1.02)
    ax.legend()
    return ax


# --- command line
def add_sweep_command(subparsers) -> None:
    """Register ``empt sweep SPEC --out DIR [--workers N] [--backend dask --scheduler ADDR]
    [--resume]``."""
    p = subparsers.add_parser(
        "sweep", help="run a Monte Carlo fault sweep into a Parquet dataset",
        description="Run the sweep described by SPEC (TOML/JSON, docs/sweeps.md); one Parquet "
                    "part per chunk of runs in --out. Prints a summary and, with --label, the "
                    "ROC AUC of the indicators.")
    p.add_argument("spec", help="sweep description (.toml or .json)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--workers", type=int, help="local threads / LocalCluster workers")
    p.add_argument("--backend", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", help="Dask scheduler address (backend dask)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep in --out")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.add_argument("--label", help="column that marks faulty runs (> 0), for ROC AUCs")
    p.add_argument("--indicators", default="fi,fi_existing",
                   help="indicators for --label (default fi,fi_existing)")
    p.add_argument("--false-alarm", type=float, default=0.05,
                   help="false-alarm rate for the printed threshold (default 0.05)")
    p.add_argument("--plot", help="ROC figure (PNG) with --label")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args) -> int:
    t0 = time.monotonic()
    table = sweep(args.spec, args.out, workers=args.workers, backend=args.backend,
                  scheduler=args.scheduler, resume=args.resume, progress=args.progress)
    status = np.asarray(table.column("status").to_numpy(zero_copy_only=False))
    n_ok = int((status == "ok").sum())
    print(f"{table.num_rows} runs ({n_ok} ok, {table.num_rows - n_ok} errors) in "
          f"{time.monotonic() - t0:.1f} s -> {args.out}")
    if n_ok < table.num_rows:
        kinds = np.asarray(table.column("error_type").to_numpy(zero_copy_only=False))
        for k in sorted(set(kinds[status != "ok"].tolist())):
            print(f"  error {k}: {int((kinds == k).sum())} runs")
    if args.label:
        inds = [s.strip() for s in args.indicators.split(",") if s.strip()]
        for ind in inds:
            c = roc(table, ind, args.label)
            op = c.threshold_at(args.false_alarm)
            print(f"  {ind:>12}: AUC {c.auc:.3f}; at {args.false_alarm:.0%} false alarms "
                  f"threshold {op.threshold:.4g} detects {op.tpr:.0%}")
        if args.plot:
            ax = plot_roc(table, args.label, inds)
            ax.figure.savefig(args.plot, dpi=120)
            print(f"wrote {args.plot}")
    return 0
