"""Monte Carlo fault sweeps: many runs of one power-train with sampled parameters.

A sweep description (a TOML/JSON file or a dict) names a base scenario, the parameters to vary
(paths into the model description or the measurement settings, each with a distribution), the
number of runs, one master seed and the per-run simulation / measurement / detection settings.
Every run executes in the Rust core (``empt_core::sweep``): apply the samples, build, simulate,
add seeded noise, run the resonance-residual pipeline, report a row. Python only resolves the
description (:mod:`empt.sweep.plan`), schedules chunks of runs on a local rayon pool or Dask
(:mod:`empt.sweep.run`), writes and reads the Parquet dataset (:mod:`empt.sweep.store`) and
analyses it (:mod:`empt.sweep.roc`; figures in :mod:`empt.plotting.roc`). See ``docs/sweeps.md``.

>>> table = empt.sweep("examples/annulus_crack_sweep.toml", "crack-sweep/")   # doctest: +SKIP
>>> curve = empt.roc(table, "fi", "crack_depth")                              # doctest: +SKIP
>>> curve.auc, curve.threshold_at(0.05)                                       # doctest: +SKIP

``empt.sweep`` is the function :func:`sweep`; this package is ``sys.modules["empt.sweep"]``.
The core's sweep kernel raises the ``Sweep*Error`` classes through this package's namespace.
"""
from __future__ import annotations

from ..errors import (RocError, SweepDistributionError, SweepError, SweepPathError,
                      SweepSettingError)
from .plan import SweepPlan, load_sweep_spec
from .roc import OperatingPoint, RocCurve, auc_by, roc
from .run import sweep
from .store import read_sweep

__all__ = ["sweep", "roc", "read_sweep", "load_sweep_spec", "SweepPlan", "RocCurve",
           "OperatingPoint", "auc_by",
           "SweepError", "SweepPathError", "SweepDistributionError", "SweepSettingError",
           "RocError"]
