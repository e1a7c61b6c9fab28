"""Running a model, and the objects that hold what comes back.

:func:`simulate`, :func:`modes`, :func:`frf`, :func:`two_mass` and :func:`two_mass_tf` pass the
model's JSON to the compiled core and wrap its answer; no physics is computed here. Result
objects unpack (``t, data = res``), index by channel name and plot through
:mod:`empt.plotting` (matplotlib imported only when a plot is asked for).
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import Any, Callable, Dict, Iterator, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .errors import InvalidOptionError, ScenarioError, UnknownChannelError
from .model import Model, _core

__all__ = [
    "simulate", "modes", "frf", "two_mass", "two_mass_tf", "load_result",
    "SimulationResult", "ModalResult", "FrequencyResponse", "ProgressBar",
]

ModelLike = Union[Model, Mapping[str, Any], str, os.PathLike]


def as_model(model: ModelLike) -> Model:
    """A :class:`Model` from a Model, a spec dict or a scenario path."""
    if isinstance(model, Model):
        return model
    if isinstance(model, Mapping):
        return Model(model)
    if isinstance(model, (str, os.PathLike)):
        from .scenario import load_scenario

        return load_scenario(model)
    raise TypeError(f"expected an empt.Model, a spec dict or a scenario path, "
                    f"not {type(model).__name__}")


# --- progress
class ProgressBar:
    """Text progress bar for ``simulate(..., progress=True)``: percent, rate, ETA on stderr.

    Parameters
    ----------
    duration : float
        Simulated time of the run (s), to report the rate in simulated seconds per second.
    stream : file, optional
        Where to write (default ``sys.stderr``).
    width : int
        Bar width in characters.
    min_interval : float
        Minimum wall time (s) between redraws.
    """

    def __init__(self, duration: float, *, stream=None, width: int = 30,
                 min_interval: float = 0.2, label: str = "simulating"):
        self.duration = float(duration)
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.min_interval = min_interval
        self.label = label
        self.start = time.perf_counter()
        self._last = -np.inf
        self._fraction = 0.0
        self.closed = False

    def __call__(self, fraction: float) -> None:
        self._fraction = min(max(float(fraction), 0.0), 1.0)
        now = time.perf_counter()
        if now - self._last < self.min_interval and self._fraction < 1.0:
            return
        self._last = now
        self.stream.write("\r" + self.line(now))
        self.stream.flush()

    def line(self, now: Optional[float] = None) -> str:
        """The bar as a string (without carriage return)."""
        now = time.perf_counter() if now is None else now
        f = self._fraction
        elapsed = max(now - self.start, 1e-9)
        filled = int(round(f * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        rate = f * self.duration / elapsed
        eta = elapsed * (1.0 - f) / f if f > 0 else float("inf")
        eta_s = _hms(eta) if np.isfinite(eta) else "--:--"
        return (f"{self.label} [{bar}] {100 * f:5.1f}%  {rate:.3g} s/s  "
                f"elapsed {_hms(elapsed)}  ETA {eta_s}")

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            if self._last > -np.inf:
                self.stream.write("\r" + self.line() + "\n")
                self.stream.flush()


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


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
    sim = _core("simulate")
    start = time.perf_counter()
    try:
        data = sim(spec_json, float(opts["duration"]), float(opts["fs"]),
                   dt=opts.get("dt"), method=opts.get("method"),
                   channels=opts.get("channels"), rtol=opts.get("rtol"), progress=callback,
                   initial=[(str(p), float(v[0]), float(v[1])) for p, v in (initial or {}).items()] or None)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    options = {k: v for k, v in opts.items() if v is not None}
    options["wall_time"] = wall
    return SimulationResult(data, fs=float(opts["fs"]), spec=spec_json, options=options)


class SimulationResult:
    """Time series of a run: ``res["generator.speed"]``, ``res.t``, ``t, data = res``.

    Parameters
    ----------
    data : dict of str -> ndarray
        ``"t"`` and one array per channel (1-D, or (n, 3) for ``X.i_abc``, (n, 2) ``X.v_dq``).
    fs : float
        Output sample rate (Hz).
    spec : str, optional
        JSON of the model that produced it.
    options : dict, optional
        The run options (duration, dt, method, ...).
    """

    def __init__(self, data: Mapping[str, Any], *, fs: float, spec: Optional[str] = None,
                 options: Optional[Mapping[str, Any]] = None):
        if "t" not in data:
            raise ValueError("a simulation result needs a 't' array")
        data = dict(data)
        #: integrator counters (steps, rejected, events, located, rhs, factorizations, method)
        self.stats: Dict[str, Any] = dict(data.pop("__stats__", None) or {})
        self._data: Dict[str, np.ndarray] = {k: np.asarray(v) for k, v in data.items()}
        self.fs = float(fs)
        self.spec_json = spec
        self.options = dict(options or {})

    @property
    def t(self) -> np.ndarray:
        """Time axis (s)."""
        return self._data["t"]

    @property
    def channels(self) -> list:
        """Channel names (without ``"t"``), in the core's order."""
        return [k for k in self._data if k != "t"]

    @property
    def data(self) -> Dict[str, np.ndarray]:
        """Channel name -> array (without ``"t"``)."""
        return {k: v for k, v in self._data.items() if k != "t"}

    @property
    def model(self) -> Optional[Model]:
        """The model that produced this result (from the stored JSON)."""
        return Model.from_json(self.spec_json) if self.spec_json else None

    @property
    def duration(self) -> float:
        t = self.t
        return float(t[-1] - t[0]) if len(t) else 0.0

    def __getitem__(self, channel: str) -> np.ndarray:
        try:
            return self._data[channel]
        except KeyError:
            import difflib

            close = difflib.get_close_matches(channel, self.channels, n=3)
            hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
            raise UnknownChannelError(
                f"no channel {channel!r} in this result{hint}; channels: "
                f"{', '.join(self.channels)}", field="channels", name=channel,
                known=self.channels) from None

    def __contains__(self, channel: object) -> bool:
        return channel in self._data

    def __iter__(self) -> Iterator[Any]:
        """``t, data = res``."""
        yield self.t
        yield self.data

    def __len__(self) -> int:
        return 2

    def __repr__(self) -> str:
        return (f"SimulationResult({len(self.t)} samples at {self.fs:g} Hz, "
                f"{self.duration:g} s, channels={self.channels})")

    def keys(self):
        return self._data.keys()

    def window(self, start: Optional[float] = None, stop: Optional[float] = None) -> "SimulationResult":
        """The part of the run with ``start <= t < stop`` (to drop a start-up transient)."""
        t = self.t
        mask = np.ones(len(t), dtype=bool)
        if start is not None:
            mask &= t >= start
        if stop is not None:
            mask &= t < stop
        return SimulationResult({k: v[mask] for k, v in self._data.items()}, fs=self.fs,
                                spec=self.spec_json, options=self.options)

    def spectrum(self, channel: str, *, start: Optional[float] = None,
                 stop: Optional[float] = None, window: Optional[str] = None,
                 detrend: bool = True) -> Tuple[np.ndarray, np.ndarray]:
        """One-sided amplitude spectrum of a channel.

        Parameters
        ----------
        channel : str
        start, stop : float, optional
            Time window (s), e.g. ``start=1.0`` to skip the start-up transient.
        window : {None, "hann"}
            Taper (periodic Hann); amplitudes are corrected for its coherent gain.
        detrend : bool
            Remove the mean (the DC bin is then ~0).

        Returns
        -------
        freq : ndarray
            Hz, ``np.fft.rfftfreq(n, 1/fs)``.
        amplitude : ndarray
            0-to-peak amplitude of each sinusoid (``2 |X_k| / n``, DC and Nyquist not doubled);
            2-D channels give one column per component.
        """
        x = self.window(start, stop)[channel].astype(float)
        n = x.shape[0]
        if n < 2:
            raise ValueError(f"{channel}: too few samples ({n}) for a spectrum")
        if detrend:
            x = x - x.mean(axis=0)
        if window is None:
            w = np.ones(n)
        elif window == "hann":
            w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)  # periodic Hann
        else:
            raise ValueError(f"window must be None or 'hann', not {window!r}")
        shape = (n,) + (1,) * (x.ndim - 1)
        spec = np.fft.rfft(x * w.reshape(shape), axis=0)
        amp = np.abs(spec) / w.sum()
        amp[1:] *= 2.0
        if n % 2 == 0:
            amp[-1] /= 2.0
        return np.fft.rfftfreq(n, 1.0 / self.fs), amp

    def plot(self, channels: Union[None, str, Sequence[str]] = None, **kw):
        """Time waveforms; see :func:`empt.plotting.plot_time`. Returns the figure."""
        from . import plotting

        return plotting.plot_time(self, channels, **kw)

    def plot_spectrum(self, channels: Union[str, Sequence[str]], **kw):
        """Amplitude spectra; see :func:`empt.plotting.plot_spectrum`. Returns the figure."""
        from . import plotting

        return plotting.plot_spectrum(self, channels, **kw)

    def save(self, path: Union[str, os.PathLike]) -> None:
        """Write an ``.npz``: every array, the sample rate, the run options and the model JSON."""
        arrays = dict(self._data)
        meta = {"fs": self.fs, "options": self.options, "format": 1}
        arrays["__meta__"] = np.array(json.dumps(meta))
        arrays["__spec__"] = np.array(self.spec_json or "")
        np.savez_compressed(path, **arrays)


def load_result(path: Union[str, os.PathLike]) -> SimulationResult:
    """Read a result written by :meth:`SimulationResult.save`."""
    with np.load(path, allow_pickle=False) as npz:
        files = list(npz.files)
        if "__meta__" not in files or "t" not in files:
            raise ScenarioError(f"{os.fspath(path)}: not an empt result file", field="")
        meta = json.loads(str(npz["__meta__"]))
        spec = str(npz["__spec__"]) or None
        data = {k: npz[k] for k in files if not k.startswith("__")}
    return SimulationResult(data, fs=meta["fs"], spec=spec, options=meta.get("options"))


# --- modes
class ModalResult:
    """Natural frequencies and mode shapes of the linearised model (mean mesh stiffness).

    Attributes
    ----------
    frequencies_hz : ndarray
        Ascending, the rigid-body mode (0 Hz) included.
    shapes : ndarray
        (ndof, nmodes), mass-normalised.
    labels : list of str
        A short description of each mode, from the core.
    dofs : list of str
        DOF names (rows of ``shapes``).
    two_mass : dict
        Two-mass reduction (5.6-5.9): ``j_eq``, ``j_l``, ``k``, ``f_n_hz``.
    kinetic_fractions : ndarray or None
        (ndof, nmodes) share of each DOF in the mode's kinetic energy, if the core gives it.
    """

    def __init__(self, data: Mapping[str, Any]):
        self.raw = dict(data)
        self.frequencies_hz = np.asarray(data["frequencies_hz"], dtype=float)
        self.shapes = np.asarray(data["shapes"], dtype=float)
        self.labels = list(data.get("labels") or [f"mode {i}" for i in
                                                   range(len(self.frequencies_hz))])
        self.dofs = list(data.get("dofs") or [])
        self.two_mass = dict(data.get("two_mass") or {})
        kf = data.get("kinetic_fractions")
        self.kinetic_fractions = None if kf is None else np.asarray(kf, dtype=float)

    def __iter__(self):
        """``f, shapes = modes(model)``."""
        yield self.frequencies_hz
        yield self.shapes

    def __len__(self) -> int:
        return len(self.frequencies_hz)

    def __repr__(self) -> str:
        f = ", ".join(f"{x:.4g}" for x in self.frequencies_hz[:8])
        more = ", ..." if len(self.frequencies_hz) > 8 else ""
        return f"ModalResult({len(self)} modes: [{f}{more}] Hz)"

    def table(self) -> str:
        """A text table: mode number, frequency, label, dominant DOF."""
        lines = [f"{'mode':>4}  {'f (Hz)':>10}  {'dominant DOF':<22} label"]
        for i, f in enumerate(self.frequencies_hz):
            dom = ""
            if self.dofs and self.shapes.size:
                weights = (self.kinetic_fractions[:, i] if self.kinetic_fractions is not None
                           else np.abs(self.shapes[:, i]))
                dom = self.dofs[int(np.argmax(weights))]
            label = self.labels[i] if i < len(self.labels) else ""
            lines.append(f"{i:>4}  {f:>10.2f}  {dom:<22} {label}")
        if self.two_mass:
            tm = self.two_mass
            lines.append("")
            lines.append("two-mass reduction (5.6-5.9): " + ", ".join(
                f"{k} = {v:.5g}" for k, v in tm.items() if isinstance(v, (int, float))))
        return "\n".join(lines)

    def plot(self, modes: Optional[Sequence[int]] = None, **kw):
        """Mode-shape figure; see :func:`empt.plotting.plot_modes`. Returns the figure."""
        from . import plotting

        return plotting.plot_modes(self, modes, **kw)


def modes(model: ModelLike) -> ModalResult:
    """Modal analysis of a model at its mean mesh stiffness (core ``modes``)."""
    return ModalResult(_core("modes")(as_model(model).to_json()))


def two_mass(model: ModelLike) -> dict:
    """Two-mass reduction (5.6-5.9) of a model: ``j_eq``, ``j_l``, ``k``, ``f_n_hz``."""
    return modes(model).two_mass


# --- frequency responses
class FrequencyResponse:
    """Complex responses on a frequency axis: ``fr.f``, ``fr["generator.speed"]``."""

    def __init__(self, f: np.ndarray, outputs: Mapping[str, Any], *, input: str = ""):
        self.f = np.asarray(f, dtype=float)
        self.outputs = {k: np.asarray(v) for k, v in outputs.items()}
        self.input = input

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.outputs[name]
        except KeyError:
            raise KeyError(f"no output {name!r}; outputs: {', '.join(self.outputs)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self.outputs

    def __iter__(self):
        """``f, outputs = fr``."""
        yield self.f
        yield self.outputs

    def __repr__(self) -> str:
        return (f"FrequencyResponse(input={self.input!r}, {len(self.f)} frequencies, "
                f"outputs={list(self.outputs)})")

    def plot(self, outputs: Union[None, str, Sequence[str]] = None, **kw):
        """Magnitude (and phase) plot; see :func:`empt.plotting.plot_frf`."""
        from . import plotting

        return plotting.plot_frf(self, outputs, **kw)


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
