"""Sweep results on disk: one Parquet part per chunk of runs, written atomically, and the
``_sweep.json`` that ties a directory to one sweep description."""
from __future__ import annotations

import glob
import json
import os
from typing import Union

import numpy as np

from ..errors import SweepSettingError

__all__ = ["read_sweep", "prepare_out", "write_part", "chunk_table"]

META = "_sweep.json"
FORMAT = 1


def _arrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - optional dependency
        raise ImportError("empt.sweep writes Parquet with pyarrow: pip install pyarrow "
                          "(or empt[parquet])") from exc
    return pa, pq


def chunk_table(plan_info: dict, cols: dict):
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


def write_part(out: str, chunk: int, table) -> None:
    """Write one chunk atomically: a hidden temp file, then os.replace."""
    _, pq = _arrow()
    final = os.path.join(out, _part_name(chunk))
    tmp = os.path.join(out, f".{_part_name(chunk)}.tmp-{os.getpid()}")
    pq.write_table(table, tmp)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, final)


def prepare_out(out: str, plan, info: dict, resume: bool) -> list:
    """Tie ``out`` to this sweep (write ``_sweep.json``, or check the one there) and return the
    parts already written; clear stale temporary files.

    Raises :class:`~empt.errors.SweepSettingError` if ``out`` holds another sweep, or holds
    results and ``resume`` is false.
    """
    meta = {"format": FORMAT, "chunk_size": plan.chunk_size, "kernel": plan.kernel_spec,
            "parameters": plan.parameters, "indicators": info["indicators"]}
    meta_path = os.path.join(out, META)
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
    return existing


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
