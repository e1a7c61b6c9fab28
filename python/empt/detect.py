"""Resonance-residual gearbox fault detection from stator current (thesis Fig 5.13, eq 5.18).

The numerics run in Rust (``empt_core::signal``); this module converts arrays, wraps results
and draws figures. See ``docs/detection.md`` for the conventions:

- dq: amplitude-invariant Park transform, q leading d, ``i_a = i_d cos th - i_q sin th`` with
  ``th = pole_pairs x`` the mechanical angle;
- the analysed component is ``i_q`` by default (``component="q" | "d" | "magnitude"``);
- spectra are 0-peak amplitudes over an integer number of shaft revolutions; the axis is in shaft
  orders and in Hz at the nominal (by default the record's mean) shaft speed.
"""
from __future__ import annotations

import argparse
import math
import os
import threading
import warnings
from typing import NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _empt
from .errors import NyquistWarning, SignalParameterError, WrongLengthError

__all__ = [
    "resonance_residual",
    "ResonanceResidual",
    "ResidualResult",
    "Spectrum",
    "amplitude_spectrum",
    "abc_to_dq",
    "dq_to_abc",
    "order_resample",
    "angle_from_tacho",
    "angle_from_encoder_counts",
    "encoder_resolution",
    "gearbox_period_revs",
    "add_white_noise",
    "quantize_adc",
    "quantize_encoder",
    "inject_machine_harmonics",
    "TESTBED_MACHINE_HARMONICS",
]

TAU = 2 * np.pi

#: PMSM structural harmonics of the testbed, orders of f_e (thesis §5.2.4, docs/model.md detection).
TESTBED_MACHINE_HARMONICS = (1, 2, 3, 4, 6, 12, 14, 16, 18, 21, 24)


class Spectrum(NamedTuple):
    """A one-sided 0-peak amplitude spectrum with its axis (unpacks as ``freq, amp``)."""

    freq: np.ndarray
    amp: np.ndarray


def _f64(x, name: str, ndim: int) -> np.ndarray:
    try:
        a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    except (TypeError, ValueError, OverflowError) as exc:
        raise SignalParameterError(f"`{name}` must be an array of numbers ({exc})", field=name,
                                   value=float("nan"), allowed="array of float") from None
    if a.ndim != ndim:
        raise WrongLengthError(
            f"`{name}` must be a {ndim}-D array, got {a.ndim}-D", field=f"{name}.ndim", expected=ndim, found=a.ndim
        )
    return a


def _param(x, field: str, kind):
    """A pipeline parameter as float or int (None stays None); anything that is not a number
    (a string, a bool, NaN or a negative number for an integer, one beyond 64 bits) is a
    :class:`SignalParameterError` naming ``field``."""
    if x is None:
        return None
    try:
        if isinstance(x, (str, bytes, bool, np.bool_)):
            raise TypeError(type(x).__name__)
        v = float(x)
        if kind is int:
            if not math.isfinite(v) or v != math.floor(v) or not 0 <= v < 2 ** 64:
                raise ValueError(x)
            return int(x)
        return v
    except (TypeError, ValueError, OverflowError):
        what = "an integer >= 0 (64-bit)" if kind is int else "a number"
        raise SignalParameterError(f"invalid parameter `{field}` = {x!r}: allowed {what}", field=field,
                                   value=float("nan"), allowed=what) from None


def _pair(x, field: str):
    try:
        lo, hi = x
        return lo, hi
    except (TypeError, ValueError):
        raise SignalParameterError(f"invalid parameter `{field}` = {x!r}: allowed (lo, hi)", field=field,
                                   value=float("nan"), allowed="(lo, hi)") from None


class ResidualResult:
    """Result of :func:`resonance_residual`.

    Attributes
    ----------
    fi : float
        ``PP(r) / sum A_GM,i`` (5.18).
    fi_existing : float or None
        Existing-method indicator: amplitude of the ``f_GF`` line in the dq spectrum over the same
        sum; ``None`` without a fault frequency.
    residual : ndarray
        ``r`` on the angle grid ``angle`` (rad); ``residual_time`` on the time samples ``time``
        (both made on first access, from ``band_spectrum``: the band's bins of the filtered
        spectrum, ``params["band_bins"]``).
    spectrum : Spectrum
        ``(freq_hz, amplitude)`` of the analysed component before zeroing; ``orders`` its axis in
        shaft orders; ``filtered_spectrum`` after zeroing and band-pass.
    mesh_amplitudes : ndarray
        ``A_GM,i`` for i = 1..n_mesh_harmonics.
    sidebands : ndarray, (n_mesh_harmonics, 2 n_sidebands + 1)
        Amplitude at ``i f_GM + j f_GF``, ``j = -n..n`` (centre column: the mesh line).
    band_sidebands : ndarray, (2 n_sidebands + 1,)
        Amplitude at ``f_centre + j f_GF`` (band centre).
    fi_tsa : float
        (5.18) on the time-synchronous average over the record's ``n_periods`` whole gearbox
        periods (``params["period_revs"]`` revolutions; one revolution when not given): its noise
        falls as ``1/sqrt(n_periods)``.
    comb_statistic, comb_p_value, comb_lines : float, float, int
        Fault-order comb: power at the ``comb_lines`` fault-order bins of the comb band (mesh and
        machine lines excluded) over the noise per bin from the band's other bins; p-value under
        white Gaussian noise alone (F distribution). ``None`` without a fault frequency.
    mesh_harmonics_used : tuple of int
        The mesh harmonics summed in (5.18): those whose window holds a machine harmonic are left
        out (``coincidences`` lists every bin shared by mesh, machine and fault lines).
    warnings : list of str
        A start-up trend in the record, lines sharing a bin; empty for a clean record.
    params : dict
        Every value used (band, harmonics, zeroing width, grid, speeds, component, period ...).

    Iterating yields ``time, residual_time`` (so ``t, r = result``).
    """

    def __init__(self, raw: dict, angle_in=None):
        p = dict(raw["params"])
        p["band_hz"] = tuple(p["band_hz"])
        p["machine_harmonics"] = tuple(p["machine_harmonics"])
        self.params = p
        self.fi = float(raw["fi"])
        self.fi_existing = None if raw["fi_existing"] is None else float(raw["fi_existing"])
        self.peak_to_peak = float(raw["peak_to_peak"])
        self.fault_amplitude = raw["fault_amplitude"]
        self._amplitude = raw["amplitude"]
        self._filtered_amplitude = raw["filtered_amplitude"]
        self._orders = None
        # the residual on the grid is made from the band's bins on first access (an inverse
        # FFT of the grid length that an indicator-only caller does not pay for)
        self._residual = raw["residual"] if raw["residual"].size else None
        self._band_spectrum = raw.get("band_spectrum")
        self.theta0 = float(raw["theta0"])
        self._angle_in = angle_in
        self._time = None
        self.mesh_amplitudes = raw["mesh_amplitudes"]
        ns = 2 * p["n_sidebands"] + 1
        sb = raw["sidebands"]
        self.sidebands = sb.reshape(-1, ns) if sb.size else sb.reshape(0, ns)
        self.band_sidebands = raw["band_sidebands"]
        self.mesh_harmonics_used = tuple(raw.get("mesh_harmonics_used", ()))
        self.coincidences = [dict(c) for c in raw.get("coincidences", ())]
        self.fi_tsa = float(raw["fi_tsa"]) if raw.get("fi_tsa") is not None else float("nan")
        self.peak_to_peak_tsa = raw.get("peak_to_peak_tsa")
        self.residual_tsa = raw.get("residual_tsa")
        self.comb_statistic = raw.get("comb_statistic")
        self.comb_lines = raw.get("comb_lines")
        self.comb_noise_bins = raw.get("comb_noise_bins")
        self.comb_p_value = raw.get("comb_p_value")
        self.comb_orders = raw.get("comb_orders")
        #: mean of the analysed component over each whole gearbox period (start-up trend test)
        self.period_means = raw.get("period_means", np.zeros(0))
        #: notes on the record (a start-up trend, lines that share a bin); empty when clean
        self.warnings: list = []

    @property
    def orders(self) -> np.ndarray:
        """Shaft order of each spectrum bin, ``k / n_revs`` (computed on first use)."""
        if self._orders is None:
            self._orders = np.arange(self._amplitude.size) / self.params["n_revs"]
        return self._orders

    @property
    def spectrum(self) -> Spectrum:
        """``(freq_hz, amplitude)`` before zeroing: :attr:`orders` at the nominal speed."""
        return Spectrum(self.orders * self.params["nominal_speed_hz"], self._amplitude)

    @property
    def filtered_spectrum(self) -> Spectrum:
        """``(freq_hz, amplitude)`` after zeroing and band-pass."""
        return Spectrum(self.orders * self.params["nominal_speed_hz"], self._filtered_amplitude)

    @property
    def band_spectrum(self) -> np.ndarray:
        """The band's bins ``params["band_bins"]`` of the filtered spectrum (complex), scaled so
        that the unnormalised inverse real FFT of the grid's length gives :attr:`residual`."""
        return self._band_spectrum

    @property
    def residual(self) -> np.ndarray:
        """The band-passed residual on the angle grid (:attr:`angle`; computed on first use)."""
        if self._residual is None:
            p = self.params
            self._residual = _empt.band_residual(self._band_spectrum, p["band_bins"][0], p["n_revs"] * p["samples_per_rev"])
        return self._residual

    @property
    def angle(self) -> np.ndarray:
        """Grid angles (rad, mechanical) of :attr:`residual`."""
        p = self.params
        return self.theta0 + np.arange(p["n_revs"] * p["samples_per_rev"]) * (TAU / p["samples_per_rev"])

    def _map_time(self):
        if self._time is None:
            p = self.params
            i0, r = _empt.residual_to_time(self.residual, self._angle_in, self.theta0, p["samples_per_rev"], p["n_revs"])
            self._time = ((i0 + np.arange(r.size)) / p["fs"], r)
        return self._time

    @property
    def time(self) -> np.ndarray:
        """Times (s from the first sample) of the samples covered by the angle grid."""
        return self._map_time()[0]

    @property
    def residual_time(self) -> np.ndarray:
        """The residual at those time samples (cubic interpolation in angle; computed on first use)."""
        return self._map_time()[1]

    def __iter__(self):
        return iter((self.time, self.residual_time))

    def __repr__(self) -> str:
        ex = "None" if self.fi_existing is None else f"{self.fi_existing:.4g}"
        return (
            f"ResidualResult(fi={self.fi:.4g}, fi_existing={ex}, band_hz={self.params['band_hz']}, "
            f"component={self.params['component']!r}, n_revs={self.params['n_revs']})"
        )

    def plot(self, fig=None, *, max_freq_hz: Optional[float] = None):
        """Spectrum, filtered spectrum and residual (Fig 5.16/5.20 style); returns the figure.

        ``fig``: a matplotlib Figure to draw into (default: a new ``pyplot`` figure).
        """
        from .plotting.detect import plot_result

        return plot_result(self, fig=fig, max_freq_hz=max_freq_hz)


# The core pipelines :func:`resonance_residual` used last, by their settings (as scipy.fft keeps
# its last plans): record after record with the same settings reuses the FFT plans and buffers.
# Two at most (each holds buffers of its last record's size); a pipeline found busy by another
# thread runs that call on a fresh copy (the core's rule), so sharing never makes a caller wait.
_SHARED: dict = {}
_SHARED_MAX = 2
_SHARED_LOCK = threading.Lock()


class ResonanceResidual:
    """The pipeline planned once (FFT plans and buffers kept) and run on many records.

    Parameters are those of :func:`resonance_residual` except the data.

    Examples
    --------
    >>> pipe = ResonanceResidual(50_000.0, mesh_order=21, fault_order=1)  # doctest: +SKIP
    >>> results = [pipe(i_abc, theta) for i_abc, theta in records]       # doctest: +SKIP
    """

    def __init__(
        self,
        fs: float,
        *,
        mesh_frequency_hz: Optional[float] = None,
        mesh_order: Optional[float] = None,
        fault_frequency_hz: Optional[float] = None,
        fault_order: Optional[float] = None,
        band_hz: Sequence[float] = (400.0, 500.0),
        band_center_hz: Optional[float] = None,
        band_half_width_hz: Optional[float] = None,
        machine_harmonics: Sequence[float] = (),
        n_mesh_harmonics: Optional[int] = None,
        zero_width: int = 1,
        samples_per_rev: Optional[int] = None,
        n_revs: Optional[int] = None,
        nominal_speed_hz: Optional[float] = None,
        n_sidebands: int = 3,
        pole_pairs: int = 2,
        component: str = "q",
        period_revs: Optional[float] = None,
        comb_band_hz: Optional[Sequence[float]] = None,
        encoder_counts_per_rev: Union[None, int, str] = "auto",
        _shared: bool = False,
    ):
        lo, hi = _pair(band_hz, "band_hz")
        if not (encoder_counts_per_rev is None or encoder_counts_per_rev == "auto"
                or (isinstance(encoder_counts_per_rev, int) and encoder_counts_per_rev > 0)):
            raise SignalParameterError(
                f"encoder_counts_per_rev must be None, 'auto' or a positive integer, not {encoder_counts_per_rev!r}",
                field="encoder_counts_per_rev", value=float("nan"), allowed="None, 'auto' or >= 1")
        # numbers converted here, a bad one named (the core checks the ranges)
        if fs is None:
            raise SignalParameterError("fs (the sample rate, Hz) is required", field="fs",
                                       value=float("nan"), allowed="> 0 Hz")
        self._fs = _param(fs, "fs", float)
        self._pole_pairs = _param(pole_pairs, "pole_pairs", int)
        if self._pole_pairs is None or not 1 <= self._pole_pairs < 2 ** 32:
            raise SignalParameterError(f"pole_pairs = {pole_pairs!r}: allowed an integer in 1..2^32-1",
                                       field="pole_pairs",
                                       value=float("nan"), allowed=">= 1")
        if not isinstance(component, str):
            raise SignalParameterError(f"component = {component!r}: allowed 'q', 'd', 'magnitude'",
                                       field="component", value=float("nan"), allowed="q, d, magnitude")
        try:
            harmonics = [_param(h, "machine_harmonics", float) for h in machine_harmonics]
        except TypeError:
            raise SignalParameterError(f"machine_harmonics = {machine_harmonics!r}: allowed a list of "
                                       f"orders", field="machine_harmonics", value=float("nan"),
                                       allowed="list of float") from None
        self._settings = dict(
            mesh_frequency_hz=_param(mesh_frequency_hz, "mesh_frequency_hz", float),
            mesh_order=_param(mesh_order, "mesh_order", float),
            fault_frequency_hz=_param(fault_frequency_hz, "fault_frequency_hz", float),
            fault_order=_param(fault_order, "fault_order", float),
            band_hz=(_param(lo, "band_hz", float), _param(hi, "band_hz", float)),
            band_center_hz=_param(band_center_hz, "band_center_hz", float),
            band_half_width_hz=_param(band_half_width_hz, "band_half_width_hz", float),
            machine_harmonics=harmonics,
            n_mesh_harmonics=3 if n_mesh_harmonics is None else _param(n_mesh_harmonics, "n_mesh_harmonics", int),
            zero_width=_param(zero_width, "zero_width", int),
            samples_per_rev=_param(samples_per_rev, "samples_per_rev", int),
            n_revs=_param(n_revs, "n_revs", int),
            nominal_speed_hz=_param(nominal_speed_hz, "nominal_speed_hz", float),
            n_sidebands=_param(n_sidebands, "n_sidebands", int),
            pole_pairs=self._pole_pairs,
            component=component,
            period_revs=_param(period_revs, "period_revs", float),
            comb_band_hz=None if comb_band_hz is None else tuple(
                _param(b, "comb_band_hz", float) for b in _pair(comb_band_hz, "comb_band_hz")),
        )
        self._encoder = encoder_counts_per_rev
        ff = self._settings["fault_frequency_hz"]
        if ff is not None and math.isfinite(self._fs) and self._fs > 0 and ff > self._fs / 2:
            warnings.warn(
                f"fault_frequency_hz = {ff:g} Hz is above the Nyquist frequency {self._fs / 2:g} Hz "
                f"of fs = {self._fs:g} Hz: the existing-method indicator fi_existing (the "
                f"fault line) cannot be measured and is NaN", NyquistWarning, stacklevel=3)
        # planned pipelines by encoder resolution (None: the angle taken as it is); the plain one
        # is built now so that bad settings fail here
        self._shared = _shared
        try:
            self._pipes: dict = {None: self._core(None)}
        except OverflowError as exc:  # an integer beyond the core's type (pole_pairs: u32 ...)
            big = [k for k, v in self._settings.items() if isinstance(v, int) and v >= 2 ** 32]
            field = big[0] if big else "parameters"
            raise SignalParameterError(f"invalid parameter `{field}` = {self._settings.get(field)!r}: "
                                       f"beyond the core's integer range ({exc})", field=field,
                                       value=float("nan"), allowed="< 2^32") from None

    def _pipe_for(self, angle: np.ndarray):
        """The planned pipeline for this angle: the encoder-smoothing one when the angle is an
        encoder staircase (given, or detected with ``"auto"``)."""
        ppr = encoder_resolution(angle) if self._encoder == "auto" else self._encoder
        if ppr not in self._pipes:
            self._pipes[ppr] = self._core(int(ppr))
        return self._pipes[ppr]

    def _core(self, ppr: Optional[int]):
        """A core pipeline for encoder resolution ``ppr``: this object's own, or (for
        :func:`resonance_residual`) the one last used with the same settings."""
        kw = dict(self._settings)
        if ppr is not None:
            kw["encoder_counts_per_rev"] = ppr
        if not self._shared:
            return _empt.ResonanceResidual(self._fs, **kw)
        key = (self._fs, tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in sorted(kw.items())))
        with _SHARED_LOCK:
            # least recently used first
            pipe = _SHARED.pop(key, None)
            if pipe is None:
                pipe = _empt.ResonanceResidual(self._fs, **kw)
            while len(_SHARED) >= _SHARED_MAX:
                _SHARED.pop(next(iter(_SHARED)))
            _SHARED[key] = pipe
            return pipe

    def __call__(self, current, angle, *, start: Optional[float] = None) -> ResidualResult:
        """Run on ``current`` ((n, 3) phases or (n, 2) dq) and the mechanical ``angle`` (rad).

        ``start`` (s) drops the record before it, e.g. a start-up transient of a record that did
        not start settled.
        """
        cur = _f64(current, "current", 2)
        ang = _f64(angle, "angle", 1)
        if start is not None:
            i0 = _start_index(start, self._fs, ang.size)
            cur, ang = np.ascontiguousarray(cur[i0:]), np.ascontiguousarray(ang[i0:])
        # the result keeps its own copy: a caller mutating its array later cannot change it
        res = ResidualResult(self._pipe_for(ang).run(cur, ang), ang.copy())
        res.warnings.extend(_record_warnings(res))
        return res

    run = __call__


def resonance_residual(
    current,
    angle,
    fs: float,
    *,
    mesh_frequency_hz: Optional[float] = None,
    mesh_order: Optional[float] = None,
    fault_frequency_hz: Optional[float] = None,
    band_hz: Sequence[float] = (400, 500),
    machine_harmonics: Sequence[float] = (),
    n_mesh_harmonics: Optional[int] = None,
    pole_pairs: int = 2,
    component: str = "q",
    fault_order: Optional[float] = None,
    band_center_hz: Optional[float] = None,
    band_half_width_hz: Optional[float] = None,
    zero_width: int = 1,
    samples_per_rev: Optional[int] = None,
    n_revs: Optional[int] = None,
    nominal_speed_hz: Optional[float] = None,
    n_sidebands: int = 3,
    period_revs: Optional[float] = None,
    comb_band_hz: Optional[Sequence[float]] = None,
    start: Optional[float] = None,
    encoder_counts_per_rev: Union[None, int, str] = "auto",
) -> ResidualResult:
    """Resonance-residual fault indicator of a stator-current record (Fig 5.13, eq 5.18).

    Parameters
    ----------
    current : array_like, (n, 3) or (n, 2)
        Phase currents ``i_a, i_b, i_c`` (A), or ``i_d, i_q``.
    angle : array_like, (n,)
        Mechanical rotor angle (rad), unwrapped and non-decreasing (an encoder count angle with
        flat runs is accepted; see :func:`angle_from_tacho` for a pulse train).
    fs : float
        Sample rate, Hz.
    mesh_frequency_hz, mesh_order : float
        Mesh frequency in Hz at the nominal speed, or as a shaft order (exactly one).
    fault_frequency_hz, fault_order : float, optional
        ``f_GF`` for the existing-method indicator and the sidebands.
    band_hz : (lo, hi)
        Pass band in Hz at the nominal speed (default 400-500, thesis §5.2.3). Or give
        ``band_center_hz`` (e.g. ``f_N`` of (5.9)) and ``band_half_width_hz``.
    machine_harmonics : sequence of float
        Orders of ``f_e`` (as seen in the dq spectrum) to zero; the testbed's list is
        :data:`TESTBED_MACHINE_HARMONICS`.
    n_mesh_harmonics : int, optional
        Mesh harmonics summed in the denominator of (5.18); default 3. All mesh harmonics below
        Nyquist are zeroed regardless.
    pole_pairs : int
        Electrical angle = ``pole_pairs x angle``.
    component : {"q", "d", "magnitude"}
        Current component analysed (default ``"q"``: torque oscillation modulates i_q).
    zero_width : int
        Half-width in bins of each zeroed line and of line-amplitude windows (default 1).
    samples_per_rev, n_revs : int, optional
        Angle grid density and revolutions analysed (defaults: never coarser than the time grid;
        all whole revolutions).
    nominal_speed_hz : float, optional
        Shaft speed (rev/s) used for Hz <-> order conversion; default the record's mean.
    n_sidebands : int
        Sidebands ``+-1..n`` of ``f_GF`` reported.
    period_revs : float, optional
        The gearbox's fundamental period in revolutions of the measured shaft (4 for the
        testbed's generator: one carrier revolution; ``operating_point["stage2.period_s"]`` x the
        shaft speed). The window is then a whole number of periods, reported as
        ``params["n_periods"]``, and ``fi_tsa`` averages over them. Without it, whole
        revolutions of the measured shaft only, which leaves gear-error lines off their bins.
    comb_band_hz : (lo, hi), optional
        Band of the fault-order comb statistic (default ``band_hz``); e.g. ``(5, 190)`` for the
        low band where most of the testbed crack's line energy is.
    start : float, optional
        Seconds dropped at the start of the record (a start-up transient). ``empt.simulate``
        records start settled, so simulated records need none.
    encoder_counts_per_rev : int, "auto" or None
        The angle is an encoder's count staircase of this resolution: it is smoothed
        (``empt_core::signal::order::angle_from_encoder``) before resampling, so the indicators
        do not depend on the counts' phase. ``"auto"`` (default) detects a staircase from the
        angle's steps (:func:`encoder_resolution`); ``None`` takes the angle as it is.

    Returns
    -------
    ResidualResult

    Raises
    ------
    SignalParameterError
        No (or two) mesh specifications, a band outside the usable range, bad settings.
    WrongLengthError, NonFiniteError, NonMonotonicError
        Bad input arrays.

    Notes
    -----
    The FFT plans and buffers of the two settings used last are kept (as ``scipy.fft`` keeps its
    plans), so calling this record after record with the same settings plans once;
    :class:`ResonanceResidual` is the same pipeline as an object of its own.
    """
    pipe = ResonanceResidual(
        fs,
        mesh_frequency_hz=mesh_frequency_hz,
        mesh_order=mesh_order,
        fault_frequency_hz=fault_frequency_hz,
        fault_order=fault_order,
        band_hz=band_hz,
        band_center_hz=band_center_hz,
        band_half_width_hz=band_half_width_hz,
        machine_harmonics=machine_harmonics,
        n_mesh_harmonics=n_mesh_harmonics,
        zero_width=zero_width,
        samples_per_rev=samples_per_rev,
        n_revs=n_revs,
        nominal_speed_hz=nominal_speed_hz,
        n_sidebands=n_sidebands,
        pole_pairs=pole_pairs,
        component=component,
        period_revs=period_revs,
        comb_band_hz=comb_band_hz,
        encoder_counts_per_rev=encoder_counts_per_rev,
        _shared=True,
    )
    return pipe(current, angle, start=start)


def encoder_resolution(angle, *, max_counts: int = 1_000_000) -> Optional[int]:
    """Counts per revolution of an encoder staircase, or None if ``angle`` is not one.

    An encoder's angle moves in whole counts of ``2 pi / N``: every step between samples is an
    integer multiple of that quantum (0, 2, 3 ... counts). The quantum is the float gcd of the
    distinct steps (Euclid's algorithm to 1e-8 rad), accepted only when ``2 pi`` over it is
    an integer ``N <= max_counts`` and the steps take at least two distinct values (0 and one
    count for an encoder coarser than a count per sample).
    """
    a = np.asarray(angle, dtype=np.float64)
    if a.ndim != 1 or a.size < 8:
        return None
    # a smooth angle is rejected on a short prefix: its distinct steps only grow with the length
    probe = np.diff(a[:4097])
    if not np.all(np.isfinite(probe)) or np.unique(np.round(probe[probe > 0], 10)).size > 64:
        return None
    if not np.all(np.isfinite(a)):
        return None
    steps = np.diff(a)
    if not np.all(np.isfinite(steps)) or np.max(np.abs(steps)) > 1e6:
        return None  # not a staircase (the core reports what is wrong with such an angle)
    # the quantum from the distinct steps of a prefix (a smooth angle has thousands of distinct
    # steps and is rejected there); every step of the record is checked against it below
    head = steps[:65536]
    pos = np.unique(np.round(head[head > 0], 10))
    # a coarse encoder (less than a count per sample) steps by 0 or 1 count: one positive step
    # and flat runs; a smooth angle has many distinct steps and no flat run
    if pos.size > 64 or pos.size == 0 or (pos.size == 1 and not np.any(head == 0)):
        return None
    q = float(pos[0])
    tol = 1e-8  # rad: far below a count of the finest encoder (6.3e-6 rad), far above rounding
    for v in pos[1:]:
        a_, b_ = float(v), q
        while b_ > tol:
            a_, b_ = b_, a_ % b_
            if b_ > a_ - tol:  # a remainder within rounding of the divisor
                b_ = 0.0
        q = a_
    if q <= 0:
        return None
    n = TAU / q
    ppr = int(round(n))
    if ppr < 1 or ppr > max_counts or abs(n - ppr) > 1e-6 * n:
        return None
    # every step a whole number of counts
    k = steps / q
    if np.max(np.abs(k - np.round(k))) > 1e-4:
        return None
    return ppr


def gearbox_period_revs(operating_point, stage: str = "stage2", machine: str = "generator") -> float:
    """The fundamental period of ``stage`` in revolutions of ``machine``'s shaft: the value of
    ``period_revs`` for that machine's current (4.0 for the testbed's generator, one carrier
    revolution), from the core's ``<stage>.period_s`` and ``<machine>.speed_rpm``."""
    return operating_point[f"{stage}.period_s"] * abs(operating_point[f"{machine}.speed_rpm"]) / 60.0


def _start_index(start: float, fs: float, n: int) -> int:
    if not (isinstance(start, (int, float)) and not isinstance(start, bool) and math.isfinite(start) and start >= 0):
        raise SignalParameterError(f"start must be a finite number of seconds >= 0, not {start!r}",
                                   field="start", value=start, allowed=">= 0 s")
    i0 = int(math.ceil(start * fs - 1e-9))
    if i0 >= n - 4:
        raise SignalParameterError(f"start = {start} s leaves fewer than 4 of the record's {n} samples",
                                   field="start", value=start, allowed=f"< {(n - 4) / fs:.6g} s")
    return max(i0, 0)


#: a start-up trend is reported when the first period's mean of the analysed current differs from the later
#: periods' by more than this fraction of the mesh amplitudes' sum (the (5.18) denominator) and
#: by more than TREND_SIGMAS standard errors of the later periods' scatter
TREND_FRACTION = 1e-3
TREND_SIGMAS = 4.0


def _record_warnings(res: ResidualResult) -> list:
    """Notes a reader should see beside the indicator: a start-up trend, lines sharing a bin.

    The trend test compares the mean of the analysed component (``i_q`` by default) over the
    record's first gearbox period (``period_revs`` revolutions, else one; the core's
    ``period_means``) with the mean over its second half: a start-up transient decays, periodic
    content averages out over whole periods, and noise is measured by the scatter of the later
    periods' means.
    """
    out = []
    means = np.asarray(res.period_means, dtype=float)
    n_groups = means.size
    if n_groups >= 6 and np.all(np.isfinite(means)):
        late = means[n_groups // 2:]
        drift = abs(float(means[0] - np.mean(late)))
        se = float(np.std(late, ddof=1)) * math.sqrt(1.0 + 1.0 / late.size)
        scale = float(np.sum(res.mesh_amplitudes))
        if drift > TREND_FRACTION * scale and drift > TREND_SIGMAS * se:
            out.append(f"start-up trend: the first period's mean of the analysed current differs from the "
                       f"later ones' by {drift:.3g} A ({drift / scale:.2g} of the mesh amplitudes, "
                       f"{drift / max(se, 1e-300):.1f} standard errors); drop the start (start=...) or "
                       f"simulate with settle='auto'")
    for c in res.coincidences:
        out.append(f"lines share bin {c['bin']} (order {c['order']:.6g}): {', '.join(c['lines'])}")
    return out


# ----------------------------------------------------------------- building blocks


def amplitude_spectrum(x, fs: float) -> Spectrum:
    """One-sided 0-peak amplitude spectrum ``(freq, amp)`` of a real record (Rust realfft)."""
    f, a = _empt.amplitude_spectrum(_f64(x, "x", 1), float(fs))
    return Spectrum(f, a)


def abc_to_dq(current, theta_e):
    """(n, 3) phase currents -> (n, 2) ``[i_d, i_q]`` at the electrical angle ``theta_e``."""
    cur = _f64(current, "current", 2)
    if cur.shape[1] != 3:
        raise WrongLengthError("current must be (n, 3)", field="current.shape[1]", expected=3, found=cur.shape[1])
    th = _f64(theta_e, "theta_e", 1)
    d, q = _empt.abc_to_dq(*(np.ascontiguousarray(cur[:, k]) for k in range(3)), th)
    return np.column_stack((d, q))


def dq_to_abc(dq, theta_e):
    """(n, 2) ``[i_d, i_q]`` -> (n, 3) phase currents (``i_a = i_d cos th - i_q sin th``)."""
    cur = _f64(dq, "dq", 2)
    if cur.shape[1] != 2:
        raise WrongLengthError("dq must be (n, 2)", field="dq.shape[1]", expected=2, found=cur.shape[1])
    th = _f64(theta_e, "theta_e", 1)
    a, b, c = _empt.dq_to_abc(np.ascontiguousarray(cur[:, 0]), np.ascontiguousarray(cur[:, 1]), th)
    return np.column_stack((a, b, c))


def order_resample(x, angle, fs: float, *, samples_per_rev: Optional[int] = None,
                   n_revs: Optional[int] = None, max_order: Optional[float] = None):
    """Resample ``x`` onto a uniform grid of the mechanical ``angle``.

    Returns ``(angle_grid, y, grid)`` with ``grid`` a dict (samples_per_rev, n_revs, speeds,
    ``anti_alias_order``, ``anti_alias_hz``, ``usable_order``).

    A grid coarser than the time grid at the slowest speed (``samples_per_rev < fs / f_min``) is
    low-passed in the angle domain, its cut-off in orders (``anti_alias_order = 0.45 p``): every
    order below ``usable_order`` (``0.36 p``, the time grid's Nyquist at the fastest speed, or
    less) comes through unchanged at every speed of a run-up, the orders above it are attenuated
    or removed. ``max_order``: the highest order the caller will read; one above
    ``usable_order`` is a :class:`SignalParameterError` instead of a silently attenuated line.
    """
    out = _empt.order_resample(
        _f64(x, "x", 1), _f64(angle, "angle", 1), _param(fs, "fs", float),
        samples_per_rev=_param(samples_per_rev, "samples_per_rev", int), n_revs=_param(n_revs, "n_revs", int)
    )
    if max_order is not None:
        mo = _param(max_order, "max_order", float)
        usable = out[2]["usable_order"]
        if not mo < usable:
            raise SignalParameterError(
                f"max_order = {mo:g} is above the usable order {usable:.6g} of this grid "
                f"(samples_per_rev = {out[2]['samples_per_rev']}, fastest speed "
                f"{out[2]['max_speed_hz']:.4g} rev/s): use samples_per_rev >= {int(np.ceil(mo / 0.36))} "
                f"or a higher fs", field="max_order", value=mo, allowed=f"< {usable:.6g}")
    return out


def angle_from_tacho(signal, pulses_per_rev: int = 1, *, threshold: Optional[float] = None) -> np.ndarray:
    """Mechanical angle (rad, 0 at the first pulse) from a tachometer pulse train."""
    return _empt.angle_from_tacho(_f64(signal, "tacho", 1), int(pulses_per_rev), threshold=threshold)


def angle_from_encoder_counts(angle) -> np.ndarray:
    """Smooth angle from a sampled encoder-count angle (flat runs between counts)."""
    return _empt.angle_from_encoder_counts(_f64(angle, "angle", 1))


# ----------------------------------------------------------------- realism helpers


def add_white_noise(x, snr_db: float, *, seed: int) -> np.ndarray:
    """Add white Gaussian noise at ``snr_db`` relative to each column's mean-square power.

    ``x`` 1-D or 2-D (columns = channels, each with its own seeded stream).
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        return _empt.add_white_noise(np.ascontiguousarray(a), float(snr_db), seed=int(seed), stream=0)
    cols = [
        _empt.add_white_noise(np.ascontiguousarray(a[:, k]), float(snr_db), seed=int(seed), stream=k)
        for k in range(a.shape[1])
    ]
    return np.column_stack(cols)


def quantize_adc(x, *, bits: int, full_scale: float) -> np.ndarray:
    """Mid-tread ADC of ``bits`` over ``[-full_scale, full_scale]`` (clipping), any shape."""
    a = np.asarray(x, dtype=np.float64)
    out = _empt.quantize_adc(np.ascontiguousarray(a.ravel()), bits=int(bits), full_scale=float(full_scale))
    return out.reshape(a.shape)


def quantize_encoder(angle, *, ppr: int) -> np.ndarray:
    """The angle an encoder of ``ppr`` counts per revolution reports (floor to a count)."""
    return _empt.quantize_encoder(_f64(angle, "angle", 1), ppr=int(ppr))


def inject_machine_harmonics(current, theta_e, orders, amplitudes, phases=None, *, frame: str = "dq") -> np.ndarray:
    """Add PMSM structural harmonics (orders of ``f_e``, 0-pk amplitudes) to (n, 3) currents.

    ``frame="dq"``: a q-axis ripple that reads at ``h f_e`` in the dq spectrum (where
    :func:`resonance_residual` zeroes ``machine_harmonics``); ``frame="abc"``: a positive-sequence
    phase harmonic at ``h f_e`` in each phase.
    """
    cur = _f64(current, "current", 2)
    orders = [float(h) for h in orders]
    amplitudes = [float(a) for a in amplitudes]
    phases = [0.0] * len(orders) if phases is None else [float(p) for p in phases]
    a, b, c = _empt.inject_harmonics(cur, _f64(theta_e, "theta_e", 1), orders, amplitudes, phases, frame=frame)
    return np.column_stack((a, b, c))
