"""Running a model: :func:`simulate`, :func:`modes`, :func:`frf`, :func:`two_mass`, :func:`two_mass_tf`.

Each passes the model's JSON to the compiled core and wraps its answer in a result object of
:mod:`empt.results`; no physics is computed here.
"""

from __future__ import annotations

import difflib
import os
import time
import warnings
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from ._core import core as _core
from ._progress import ProgressBar
from .errors import (CancelledError, InvalidOptionError, ScenarioError, StallWarning,
                     UnknownChannelError)
from .model import Model, component_names, is_positive_number
from .results import FrequencyResponse, ModalResult, SimulationResult
from .scenario import resolve_model

__all__ = ["simulate", "modes", "frf", "two_mass", "two_mass_tf", "as_model", "ModelLike",
           "STALL_TOLERANCE"]

#: A speed-controlled machine whose recorded mean speed differs from its constant command by
#: more than this fraction of the command is reported as stalled (:class:`StallWarning`).
STALL_TOLERANCE = 0.1

ModelLike = Union[Model, Mapping[str, Any], str, os.PathLike]


def as_model(model: ModelLike) -> Model:
    """A :class:`Model` from a Model, a spec dict, a scenario path, a preset name
    (``"testbed:I"``) or a shipped scenario's name (:func:`empt.scenario.resolve_model`)."""
    if isinstance(model, Model):
        return model
    if isinstance(model, Mapping):
        return Model(model)
    if isinstance(model, (str, os.PathLike)):
        return resolve_model(model)
    raise ScenarioError(f"expected an empt.Model, a spec dict, a scenario path or a preset name "
                        f"(testbed:I), not {type(model).__name__}", field="model")


# --- simulation
def _max_steps(v) -> Optional[int]:
    """`max_steps` checked: None or an int >= 1."""
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v < 2**63:
        raise InvalidOptionError(f"simulate(): max_steps = {v!r}: allowed an integer >= 1",
                                 field="max_steps", value=repr(v), allowed="integer >= 1")
    return int(v)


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
    max_steps: Optional[int] = None,
) -> "SimulationResult":
    """Integrate a model in time.

    Parameters
    ----------
    model : Model, dict, path or name
        The power-train: a scenario path (loaded with :func:`empt.load_scenario`), a preset
        name (``"testbed"``, ``"testbed:II"``) or a shipped scenario's name
        (``"testbed-cracked"``), as the command line's SCENARIO.
    duration : float, optional
        Simulated time (s). Default: ``model.simulation["duration"]``.
    fs : float, optional
        Output sample rate (Hz). Default: ``model.simulation["fs"]``.
    dt : float, optional
        Integration step (s); default chosen by the core.
    method : {"galpha", "dopri5", "tsit5", "exponential"}, optional
        Integrator (core default if None): generalized-alpha implicit, Dormand-Prince 5(4),
        Tsitouras 5(4) or exponential time differencing (ETD2RK on each element-state
        combination's linearisation, the linear part propagated exactly; see
        "The exponential method" in ``docs/benchmarks.md`` for where it wins). ``"tsit5"`` takes the same tolerances and
        events as ``"dopri5"`` and is the cheaper of the two at a given accuracy (about 12% fewer
        evaluations on the testbed).
    channels : list of str, optional
        Output channels (``model.summary()["channels"]`` lists them); default the core's set.
    rtol : float, optional
        Relative tolerance of the adaptive method: a bound on each step's local error, so the
        error of the record can be larger (for ``"exponential"`` on a run-up, about 4x at
        rtol 1e-6; ``docs/benchmarks.md``).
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
    max_steps : int, optional
        Step budget: trial steps (accepted and rejected) before the run stops with
        :class:`~empt.errors.StepBudgetError`, which names the time, the last step and the state
        whose error limited it. Default ``1e5 + 5e6 x (duration + settle)``, 125x what the
        testbed needs; a fixed-step ``galpha`` run needing more is refused before it starts.
        Whatever the budget, ``progress`` is called (and Ctrl-C seen) every 50 ms of wall time.

    Returns
    -------
    SimulationResult

    Raises
    ------
    empt.errors.ModelError, empt.errors.IntegrationError
        (subclasses) from the core; ``CancelledError`` if interrupted (Ctrl-C, or
        ``KeyboardInterrupt`` raised by the progress callback); ``InvalidOptionError`` for an
        option that is not a finite positive number (a string ``"0.1"`` included);
        ``InvalidParameterError`` naming the field for NaN / infinity in the description.

    Warns
    -----
    StallWarning, FaultDepthWarning, ModelWarning
        A speed-controlled machine off its command by more than :data:`STALL_TOLERANCE`, a
        fault deeper than its mesh stiffness, an overridden ``reference``; the messages are
        also in ``result.warnings``.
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
    for key in ("duration", "fs", "dt", "rtol"):
        if opts.get(key) is not None and not is_positive_number(opts[key]):
            raise InvalidOptionError(
                f"simulate(): {key} = {opts[key]!r}: allowed a finite number > 0"
                + (" (a number, not a string)" if isinstance(opts[key], str) else ""),
                field=key, value=repr(opts[key]), allowed="finite, > 0")
    if opts.get("method") is not None and not isinstance(opts["method"], str):
        raise InvalidOptionError(f"simulate(): method = {opts['method']!r}: allowed 'galpha', "
                                 f"'dopri5', 'tsit5', 'exponential'", field="method",
                                 value=repr(opts["method"]),
                                 allowed="galpha, dopri5, tsit5, exponential")
    if opts.get("channels") is not None:
        if isinstance(opts["channels"], str):
            opts["channels"] = [c.strip() for c in opts["channels"].split(",") if c.strip()]
        try:
            opts["channels"] = list(opts["channels"])
        except TypeError:
            raise InvalidOptionError(f"simulate(): channels = {opts['channels']!r}: allowed a "
                                     f"list of channel names", field="channels",
                                     value=repr(opts["channels"]), allowed="list of str") from None
        bad = [c for c in opts["channels"] if not isinstance(c, str)]
        if bad:
            raise InvalidOptionError(f"simulate(): channel {bad[0]!r} is not a name",
                                     field="channels", value=repr(bad[0]), allowed="str")
    if initial is not None and not isinstance(initial, Mapping):
        raise InvalidOptionError(f"simulate(): initial must be a dict port -> (angle, speed), "
                                 f"not {type(initial).__name__}", field="initial",
                                 value=repr(initial), allowed="dict")
    try:
        initial_list = [(str(p), float(v[0]), float(v[1])) for p, v in (initial or {}).items()]
    except (TypeError, ValueError, IndexError):
        raise InvalidOptionError(f"simulate(): initial = {initial!r}: allowed "
                                 f"{{port: (angle_offset, speed_offset)}}", field="initial",
                                 value=repr(initial), allowed="{port: (float, float)}") from None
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
        if initial:
            settle_s = 0.0
        else:
            with component_names(m.spec):
                settle_s = float(_core("settle_time")(m.built())[0])
    elif isinstance(settle, (int, float)) and not isinstance(settle, bool):
        settle_s = float(settle)
        if not settle_s >= 0 or settle_s == float("inf"):
            raise InvalidOptionError(f"settle must be 'auto' or seconds >= 0, not {settle!r}",
                                     field="settle", value=repr(settle), allowed="'auto' or >= 0 s")
    else:
        raise InvalidOptionError(f"settle must be 'auto' or seconds, not {settle!r}",
                                 field="settle", value=repr(settle), allowed="'auto' or >= 0 s")
    sim = _core("simulate")
    start = time.perf_counter()
    try:
        with component_names(m.spec):
            data = sim(m.built(), float(opts["duration"]), float(opts["fs"]),
                       dt=opts.get("dt"), method=opts.get("method"),
                       channels=opts.get("channels"), rtol=opts.get("rtol"), progress=callback,
                       initial=initial_list or None, settle=settle_s,
                       max_steps=_max_steps(max_steps))
    except KeyboardInterrupt as exc:
        raise CancelledError(f"simulation of {m.name or 'the model'!r} cancelled (interrupt)",
                             cause="KeyboardInterrupt") from exc
    except UnknownChannelError as exc:
        raise _channel_error(exc) from None
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    options = {k: v for k, v in opts.items() if v is not None}
    options["wall_time"] = wall
    options["settle"] = settle_s
    res = SimulationResult(data, fs=float(opts["fs"]), spec=spec_json, options=options)
    notes = m.lint() + [(StallWarning, n) for n in _stall_notes(m, res)]
    res.warnings = [msg for _, msg in notes]
    for category, msg in notes:
        warnings.warn(msg, category, stacklevel=2)
    return res


def _channel_error(exc: UnknownChannelError) -> UnknownChannelError:
    """The core's error, with a suggestion instead of every channel name."""
    name = str(getattr(exc, "name", ""))
    known = getattr(exc, "known", "")
    known = [k.strip() for k in known.split(",")] if isinstance(known, str) else list(known or [])
    close = difflib.get_close_matches(name, known, n=3)
    hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
    head = ", ".join(known[:6])
    return UnknownChannelError(
        f"unknown output channel {name!r}{hint}; the model has {len(known)} channels "
        f"({head}, ...; model.summary()['channels'] lists them)",
        field="channels", name=name, known=known, suggestions=close)


def _stall_notes(model: Model, res: SimulationResult) -> list:
    """A note per speed-controlled machine (constant command) whose recorded mean speed is off
    its command by more than :data:`STALL_TOLERANCE` of it."""
    notes = []
    for comp in model.spec.get("components", []):
        drive = comp.get("drive") if comp.get("type") == "pmsm" else None
        if not isinstance(drive, dict) or drive.get("kind") != "vector_control":
            continue
        speed = drive.get("speed")
        if not isinstance(speed, dict) or speed.get("kind") != "constant":
            continue
        channel = f"{comp['name']}.speed"
        if channel not in res or len(res[channel]) == 0:
            continue
        try:
            command = float(speed["rpm"]) * 2 * np.pi / 60
        except (KeyError, TypeError, ValueError):
            continue
        mean = float(np.mean(res[channel]))
        if command == 0 or not np.isfinite(mean):
            continue
        if abs(mean - command) > STALL_TOLERANCE * abs(command):
            notes.append(
                f"{comp['name']} did not track its speed command: mean {channel} = {mean:.4g} "
                f"rad/s against {command:.4g} rad/s commanded ({comp['name']}.drive.speed; "
                f"tolerance {STALL_TOLERANCE:.0%}); the drive may be stalled or unstable "
                f"(check {comp['name']}.drive.speed_kp / speed_ki / v_max)")
    return notes


def modes(model: ModelLike) -> ModalResult:
    """Modal analysis of a model at its mean mesh stiffness (core ``modes``)."""
    m = as_model(model)
    with component_names(m.spec):
        return ModalResult(_core("modes")(m.built()))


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
    m = as_model(model)
    with component_names(m.spec):
        out = _core("frf")(m.built(), input_port, f)
    return FrequencyResponse(f, dict(out["outputs"]), input=input_port)


def two_mass_tf(model: ModelLike, freqs_hz: Any) -> FrequencyResponse:
    """Transfer functions of the two-mass reduction: ``G1`` (5.8) and ``G2`` (5.17)."""
    f = np.asarray(freqs_hz, dtype=float)
    m = as_model(model)
    with component_names(m.spec):
        out = _core("two_mass_tf")(m.built(), f)
    fr = FrequencyResponse(f, {"G1": out["g1"], "G2": out["g2"]}, input="two_mass")
    #: the reduction's numbers: j_eq, j_l, k, f_n_hz, coupling
    fr.two_mass = {k: out[k] for k in ("j_eq", "j_l", "k", "f_n_hz", "coupling")}
    return fr
