"""Running a model: :func:`simulate`, :func:`modes`, :func:`frf`, :func:`two_mass`, :func:`two_mass_tf`.

Each passes the model's JSON to the compiled core and wraps its answer in a result object of
:mod:`empt.results`; no physics is computed here.
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from ._core import core as _core
from ._progress import ProgressBar
from .errors import InvalidOptionError
from .model import Model
from .results import FrequencyResponse, ModalResult, SimulationResult
from .scenario import load_scenario

__all__ = ["simulate", "modes", "frf", "two_mass", "two_mass_tf", "as_model", "ModelLike"]

ModelLike = Union[Model, Mapping[str, Any], str, os.PathLike]


def as_model(model: ModelLike) -> Model:
    """A :class:`Model` from a Model, a spec dict or a scenario path."""
    if isinstance(model, Model):
        return model
    if isinstance(model, Mapping):
        return Model(model)
    if isinstance(model, (str, os.PathLike)):
        return load_scenario(model)
    raise TypeError(f"expected an empt.Model, a spec dict or a scenario path, "
                    f"not {type(model).__name__}")


# --- simulation
def simulate(
    model: ModelLike,
    duration: Optional[float] = None,
    fs: Optional[float] = None,
    dt: Optional[float] = None,
    method: Optional[str] = None,
    channels: Optional[Sequence[str]] = None,
    *,
    rtol: Optional[float] = None,
    progress: Union[None, bool, Callable[[float], None]] = None,
    initial: Optional[Mapping[str, Any]] = None,
    settle: Union[str, float] = "auto",
) -> "SimulationResult":
    """Integrate a model in time.

    Parameters
    ----------
    model : Model, dict or path
        The power-train (a scenario path is loaded with :func:`empt.load_scenario`).
    duration : float, optional
        Simulated time (s). Default: ``model.simulation["duration"]``.
    fs : float, optional
        Output sample rate (Hz). Default: ``model.simulation["fs"]``.
    dt : float, optional
        Integration step (s); default chosen by the core.
    method : {"galpha", "dopri5", "tsit5"}, optional
        Integrator (core default if None): generalized-alpha implicit, Dormand-Prince 5(4) or
        Tsitouras 5(4). ``"tsit5"`` takes the same tolerances and events as ``"dopri5"`` and is
        the cheaper of the two at a given accuracy (about 12% fewer evaluations on the testbed).
    channels : list of str, optional
        Output channels (``model.summary()["channels"]`` lists them); default the core's set.
    rtol : float, optional
        Relative tolerance of the adaptive method.
    progress : bool or callable, optional
        ``True`` draws a text progress bar on stderr; a callable gets the completed fraction
        (raise ``KeyboardInterrupt`` in it to cancel).
    initial : dict, optional
        ``{port: (angle_offset, speed_offset)}`` added to the steady operating point, e.g. to
        start a free vibration.
    settle : "auto" or float, optional
        Pre-roll (s) simulated before ``t = 0`` and not recorded, so that the first recorded
        sample is already on the settled (periodic) response. ``"auto"`` (default) takes the
        time for the slowest mode of the linearised drive to decay by 1e-4
        (``empt_core::settle::settle_time``; 1.15 s for the testbed at condition I, capped at
        10 s); ``0`` starts the record at the operating point, with its start-up transient
        (about 1e-5 A in the testbed's generator ``i_q``). ``t`` always starts at 0. With
        ``initial`` given, ``"auto"`` means 0.

    Returns
    -------
    SimulationResult

    Raises
    ------
    empt.errors.ModelError, empt.errors.IntegrationError
        (subclasses) from the core; ``CancelledError`` if interrupted.
    """
    m = as_model(model)
    opts = dict(m.simulation)
    given = {"duration": duration, "fs": fs, "dt": dt, "method": method, "channels": channels,
             "rtol": rtol}
    opts.update({k: v for k, v in given.items() if v is not None})
    for key in ("duration", "fs"):
        if opts.get(key) is None:
            raise InvalidOptionError(
                f"simulate() needs {key} (argument or the model's [simulation] table)",
                field=key, value=None, allowed="> 0")
    if opts.get("channels") is not None:
        if isinstance(opts["channels"], str):
            opts["channels"] = [c.strip() for c in opts["channels"].split(",") if c.strip()]
        opts["channels"] = list(opts["channels"])
    bar = None
    if progress is True:
        bar = ProgressBar(float(opts["duration"]))
        callback: Optional[Callable[[float], None]] = bar
    elif progress is None or progress is False:
        callback = None
    elif callable(progress):
        callback = progress
    else:
        raise InvalidOptionError("progress must be a bool or a callable", field="progress",
                                 value=repr(progress), allowed="bool or callable")
    spec_json = m.to_json()
    if isinstance(settle, str):
        if settle != "auto":
            raise InvalidOptionError(f"settle must be 'auto' or seconds, not {settle!r}",
                                     field="settle", value=settle, allowed="'auto' or >= 0 s")
        # a free vibration from `initial` must not decay before the record starts
        settle_s = 0.0 if initial else float(_core("settle_time")(spec_json)[0])
    elif isinstance(settle, (int, float)) and not isinstance(settle, bool):
        settle_s = float(settle)
    else:
        raise InvalidOptionError(f"settle must be 'auto' or seconds, not {settle!r}",
                                 field="settle", value=repr(settle), allowed="'auto' or >= 0 s")
    sim = _core("simulate")
    start = time.perf_counter()
    try:
        data = sim(spec_json, float(opts["duration"]), float(opts["fs"]),
                   dt=opts.get("dt"), method=opts.get("method"),
                   channels=opts.get("channels"), rtol=opts.get("rtol"), progress=callback,
                   initial=[(str(p), float(v[0]), float(v[1])) for p, v in (initial or {}).items()] or None,
                   settle=settle_s)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    options = {k: v for k, v in opts.items() if v is not None}
    options["wall_time"] = wall
    options["settle"] = settle_s
    return SimulationResult(data, fs=float(opts["fs"]), spec=spec_json, options=options)


def modes(model: ModelLike) -> ModalResult:
    """Modal analysis of a model at its mean mesh stiffness (core ``modes``)."""
    return ModalResult(_core("modes")(as_model(model).to_json()))


def two_mass(model: ModelLike) -> dict:
    """Two-mass reduction (5.6-5.9) of a model: ``j_eq``, ``j_l``, ``k``, ``f_n_hz``."""
    return modes(model).two_mass


def frf(model: ModelLike, input_port: str, freqs_hz: Any) -> FrequencyResponse:
    """Frequency response from a torque at ``input_port`` to the generator outputs (core ``frf``).

    Parameters
    ----------
    model : Model, dict or path
    input_port : str
        Port where a unit harmonic torque is applied, e.g. ``"stage2.sun"``.
    freqs_hz : array_like
        Frequencies (Hz).
    """
    f = np.asarray(freqs_hz, dtype=float)
    out = _core("frf")(as_model(model).to_json(), input_port, f)
    return FrequencyResponse(f, dict(out["outputs"]), input=input_port)


def two_mass_tf(model: ModelLike, freqs_hz: Any) -> FrequencyResponse:
    """Transfer functions of the two-mass reduction: ``G1`` (5.8) and ``G2`` (5.17)."""
    f = np.asarray(freqs_hz, dtype=float)
    out = _core("two_mass_tf")(as_model(model).to_json(), f)
    fr = FrequencyResponse(f, {"G1": out["g1"], "G2": out["g2"]}, input="two_mass")
    #: the reduction's numbers: j_eq, j_l, k, f_n_hz, coupling
    fr.two_mass = {k: out[k] for k in ("j_eq", "j_l", "k", "f_n_hz", "coupling")}
    return fr
