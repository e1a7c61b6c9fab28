"""empt: dynamics of electro-mechanical power-trains and gearbox fault detection from current.

Build a power-train from components (or take the thesis testbed), simulate it with an
event-aware Rust integrator, get its modes and transfer functions, and run the
resonance-residual fault detection on simulated or measured stator current.

>>> import empt
>>> model = empt.testbed("I", fault=empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7))
>>> res = empt.simulate(model, duration=1.0, fs=50_000)          # doctest: +SKIP
>>> res["generator.i_q"]                                          # doctest: +SKIP
"""
from __future__ import annotations

from . import errors
from .errors import EmptError
from .model import Model, ToothFault
from .presets import testbed
from .scenario import load_scenario
from .result import (FrequencyResponse, ModalResult, SimulationResult, frf, load_result,
                     modes, simulate, two_mass, two_mass_tf)
from . import detect, frequencies, io
from .detect import *  # noqa: F401,F403
from .detect import __all__ as _detect_all
from .frequencies import *  # noqa: F401,F403
from .frequencies import __all__ as _freq_all
from .io import read_measurement
from .rattle import *  # noqa: F401,F403
from .rattle import __all__ as _rattle_all
from . import rattle, realism, reproduce
from .sweep import *  # noqa: F401,F403
from .sweep import __all__ as _sweep_all

__version__ = "0.1.0"

__all__ = ["EmptError", "errors", "Model", "ToothFault", "testbed", "load_scenario",
           "simulate", "SimulationResult", "load_result", "modes", "ModalResult", "frf",
           "two_mass", "two_mass_tf", "FrequencyResponse", "rattle", "realism", "reproduce", "detect", "frequencies", "io",
           "read_measurement"] + list(_detect_all) + list(_freq_all) + list(_rattle_all) + list(_sweep_all)
