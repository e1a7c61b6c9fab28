"""empt: dynamics of electro-mechanical power-trains and gearbox fault detection from current.

Build a power-train from components (or take the thesis testbed), simulate it with an
event-aware Rust integrator, get its modes and transfer functions, and run the
resonance-residual fault detection on simulated or measured stator current.

>>> import empt
>>> model = empt.testbed("I", fault=empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7))
>>> res = empt.simulate(model, duration=1.0, fs=50_000)          # doctest: +SKIP
>>> res["generator.i_q"]                                          # doctest: +SKIP

Modules, each importing only those above it: :mod:`~empt.errors`; :mod:`~empt.model`
(the description), :mod:`~empt.presets`, :mod:`~empt.scenario` (files); :mod:`~empt.results`
(result objects), :mod:`~empt.run` (simulate, modes, frf); :mod:`~empt.frequencies`,
:mod:`~empt.detect`, :mod:`~empt.io`, :mod:`~empt.realism`, :mod:`~empt.rattle`, :mod:`~empt.runup`;
:mod:`~empt.fmi` (FMU export, co-simulation);
:mod:`empt.sweep <empt.sweep.plan>` (a package: plan, run, store, roc); :mod:`~empt.reproduce`;
:mod:`~empt.plotting` (one module per figure family; result objects' ``.plot()`` import it when
called); :mod:`~empt.cli` (the ``empt`` command, one module per command group).
"""
from __future__ import annotations

from . import errors
from .errors import EmptError
from .model import Model, ToothFault
from .presets import testbed
from .scenario import load_scenario
from .results import FrequencyResponse, ModalResult, SimulationResult, load_result
from .run import frf, modes, simulate, two_mass, two_mass_tf
from . import detect, frequencies, io
from .detect import *  # noqa: F401,F403
from .detect import __all__ as _detect_all
from .frequencies import *  # noqa: F401,F403
from .frequencies import __all__ as _freq_all
from .io import read_measurement
from .rattle import *  # noqa: F401,F403
from .rattle import __all__ as _rattle_all
from . import rattle, realism, reproduce
from . import gears
from .detectability import DetectabilityResult, detectability
from .runup import RunupResult, runup
from . import fmi
from .fmi import Session, cosimulate, export_fmu
from .sweep import *  # noqa: F401,F403  (binds empt.sweep to the function sweep())
from .sweep import __all__ as _sweep_all
from .plotting.roc import plot_auc_versus, plot_roc
from .cli.sweep import add_sweep_command
from .cli.detect import add_detect_command

__version__ = "0.1.0"

__all__ = ["EmptError", "errors", "Model", "ToothFault", "testbed", "load_scenario",
           "simulate", "SimulationResult", "load_result", "modes", "ModalResult", "frf",
           "two_mass", "two_mass_tf", "FrequencyResponse", "rattle", "realism", "reproduce", "gears",
           "detect", "frequencies", "io", "read_measurement",
           "plot_roc", "plot_auc_versus", "add_sweep_command", "add_detect_command",
           "detectability", "DetectabilityResult", "runup", "RunupResult",
           "fmi", "export_fmu", "cosimulate", "Session",
           ] + list(_detect_all) + list(_freq_all) + list(_rattle_all) + list(_sweep_all)
