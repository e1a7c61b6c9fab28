"""What a run returns: :class:`SimulationResult`, :class:`ModalResult`, :class:`FrequencyResponse`.

Result objects unpack (``t, data = res``), index by channel name and plot through
:mod:`empt.plotting` (imported, with matplotlib, only when a plot is asked for). Spectra are the
core's (``empt_core::signal::AmplitudeSpectrum``).
"""

from __future__ import annotations

import difflib
import json
import os
from typing import Any, Dict, Iterator, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from ._core import core as _core
from .errors import ScenarioError, UnknownChannelError
from .model import Model

__all__ = ["SimulationResult", "ModalResult", "FrequencyResponse", "load_result"]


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
        #: integrator counters (steps, rejected, events, located, rhs, factorizations, jacobians,
        #: short_steps: the exponential method's steps taken by DOPRI5, method)
        self.stats: Dict[str, Any] = dict(data.pop("__stats__", None) or {})
        self._data: Dict[str, np.ndarray] = {k: np.asarray(v) for k, v in data.items()}
        self.fs = float(fs)
        self.spec_json = spec
        self.options = dict(options or {})
        #: notes on the run (a stalled drive, a fault deeper than the mesh stiffness), also
        #: issued as :class:`~empt.errors.EmptWarning` warnings by :func:`empt.simulate`
        self.warnings: list = []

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
        out = SimulationResult({k: v[mask] for k, v in self._data.items()}, fs=self.fs,
                               spec=self.spec_json, options=self.options)
        out.warnings = list(self.warnings)
        return out

    def spectrum(self, channel: str, *, start: Optional[float] = None,
                 stop: Optional[float] = None, window: Optional[str] = None,
                 detrend: bool = True) -> Tuple[np.ndarray, np.ndarray]:
        """One-sided amplitude spectrum of a channel (the core's ``amplitude_spectrum``).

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
            Hz, ``k fs / n``.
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
            w, gain = None, 1.0
        elif window == "hann":
            w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)  # periodic Hann
            gain = n / w.sum()  # the core scales by 1/n; a taper's coherent gain is sum(w)/n
        else:
            raise ValueError(f"window must be None or 'hann', not {window!r}")
        spectrum = _core("amplitude_spectrum")
        columns = x.reshape(n, -1)
        freq = None
        amps = []
        for k in range(columns.shape[1]):
            col = columns[:, k] if w is None else columns[:, k] * w
            freq, amp = spectrum(np.ascontiguousarray(col), self.fs)
            amps.append(np.asarray(amp) * gain)
        amp = amps[0] if x.ndim == 1 else np.column_stack(amps).reshape((len(amps[0]),) + x.shape[1:])
        return np.asarray(freq), amp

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


