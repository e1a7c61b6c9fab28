"""Figures of results. matplotlib is imported only here, and only when a plot is drawn.

Every function returns the matplotlib ``Figure``; pass ``ax=`` to draw into existing axes.
The CLI selects the non-interactive Agg backend before calling these.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .result import FrequencyResponse, ModalResult, SimulationResult

__all__ = ["plot_time", "plot_spectrum", "plot_spectra_compare", "plot_modes", "plot_frf",
           "use_agg"]

_UNITS = {
    "theta": "rad", "speed": "rad/s", "accel": "rad/s²", "i_d": "A", "i_q": "A", "i_abc": "A",
    "v_dq": "V", "v_d": "V", "v_q": "V", "torque": "N·m", "encoder": "rad", "force": "N",
    "dte": "m",
}


def use_agg() -> None:
    """Select the non-interactive Agg backend (for scripts and the CLI)."""
    import matplotlib

    matplotlib.use("Agg")


def _plt():
    import matplotlib.pyplot as plt

    return plt


def _unit(channel: str) -> str:
    return _UNITS.get(channel.rsplit(".", 1)[-1], "")


def _as_list(channels: Union[None, str, Sequence[str]], default: Sequence[str]) -> list:
    if channels is None:
        return list(default)
    if isinstance(channels, str):
        return [channels]
    return list(channels)


def _default_channels(res: "SimulationResult") -> list:
    preferred = ["motor.speed", "generator.speed", "generator.i_q", "generator.i_d",
                 "generator.torque"]
    chosen = [c for c in preferred if c in res]
    return chosen or res.channels[:4]


def plot_time(res: "SimulationResult", channels: Union[None, str, Sequence[str]] = None, *,
              start: Optional[float] = None, stop: Optional[float] = None,
              title: Optional[str] = None, fig=None):
    """One panel per channel against time.

    Parameters
    ----------
    res : SimulationResult
    channels : str or list of str, optional
        Default: drive and generator speeds, generator currents and torque.
    start, stop : float, optional
        Time window (s).
    """
    plt = _plt()
    names = _as_list(channels, _default_channels(res))
    part = res.window(start, stop)
    if fig is None:
        fig = plt.figure(figsize=(9, 1.9 * len(names) + 0.8))
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names):
        y = part[name]
        if y.ndim == 2:
            for j in range(y.shape[1]):
                ax.plot(part.t, y[:, j], lw=0.7, label=f"{name}[{j}]")
            ax.legend(loc="upper right", fontsize="small")
        else:
            ax.plot(part.t, y, lw=0.7)
        unit = _unit(name)
        ax.set_ylabel(f"{name}\n({unit})" if unit else name, fontsize="small")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_spectrum(res: "SimulationResult", channels: Union[str, Sequence[str]], *,
                  fmax: Optional[float] = None, fmin: float = 0.0,
                  start: Optional[float] = None, window: Optional[str] = "hann",
                  logy: bool = True, ax=None, label: Optional[str] = None,
                  marks: Optional[Mapping[str, float]] = None):
    """Amplitude spectra (0-pk) of channels, from :meth:`SimulationResult.spectrum`.

    Parameters
    ----------
    fmin, fmax : float
        Frequency range (Hz).
    start : float, optional
        Skip the start-up transient (s).
    marks : dict of label -> Hz, optional
        Vertical lines, e.g. ``{"f_GM": 210.0}`` (values from the core's operating point).
    """
    plt = _plt()
    names = _as_list(channels, [])
    if ax is None:
        fig, ax = plt.subplots(figsize=(9, 4))
    else:
        fig = ax.figure
    for name in names:
        f, a = res.spectrum(name, start=start, window=window)
        sel = (f >= fmin) & (f <= (fmax if fmax is not None else f[-1]))
        a = a if a.ndim == 1 else a[:, 0]
        ax.plot(f[sel], a[sel], lw=0.7, label=label or name)
    _finish_spectrum(ax, names, logy, marks)
    return fig


def plot_spectra_compare(results: Mapping[str, "SimulationResult"], channel: str, *,
                         fmin: float = 0.0, fmax: Optional[float] = None,
                         start: Optional[float] = None, window: Optional[str] = "hann",
                         logy: bool = True, band: Optional[Tuple[float, float]] = None,
                         marks: Optional[Mapping[str, float]] = None, title: Optional[str] = None):
    """One channel's spectrum for several runs overlaid (e.g. healthy vs faulty).

    ``band`` shades a frequency band (e.g. the resonance band of the fault indicator).
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for label, res in results.items():
        f, a = res.spectrum(channel, start=start, window=window)
        a = a if a.ndim == 1 else a[:, 0]
        sel = (f >= fmin) & (f <= (fmax if fmax is not None else f[-1]))
        ax.plot(f[sel], a[sel], lw=0.7, label=label)
    if band is not None:
        ax.axvspan(band[0], band[1], color="0.85", zorder=0, label=f"{band[0]:g}-{band[1]:g} Hz")
    _finish_spectrum(ax, [channel], logy, marks)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def _finish_spectrum(ax, names, logy, marks) -> None:
    if marks:
        for i, (lab, fx) in enumerate(marks.items()):
            ax.axvline(fx, color=f"C{(i + 3) % 10}", ls="--", lw=0.8, label=f"{lab} = {fx:.4g} Hz")
    if logy:
        ax.set_yscale("log")
    unit = _unit(names[0]) if names else ""
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"amplitude, 0-pk ({unit})" if unit else "amplitude, 0-pk")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")


def plot_modes(modal: "ModalResult", modes: Optional[Sequence[int]] = None, *,
               skip_rigid: bool = True, max_modes: int = 8, fig=None):
    """Mode shapes as bar charts over the DOFs, one panel per mode.

    Parameters
    ----------
    modes : list of int, optional
        Mode indices; default the first ``max_modes`` flexible modes (rigid mode skipped).
    """
    plt = _plt()
    n = len(modal.frequencies_hz)
    if modes is None:
        first = 1 if (skip_rigid and n > 1 and modal.frequencies_hz[0] < 1e-6 * max(
            1.0, float(np.max(modal.frequencies_hz)))) else 0
        modes = list(range(first, min(n, first + max_modes)))
    modes = list(modes)
    dofs = modal.dofs or [str(i) for i in range(modal.shapes.shape[0])]
    if fig is None:
        fig = plt.figure(figsize=(max(7.0, 0.45 * len(dofs) + 3), 1.8 * len(modes) + 1.2))
    axes = fig.subplots(max(len(modes), 1), 1, sharex=True, squeeze=False)[:, 0]
    x = np.arange(len(dofs))
    for ax, i in zip(axes, modes):
        shape = modal.shapes[:, i]
        peak = np.max(np.abs(shape)) or 1.0
        ax.bar(x, shape / peak, color=["C0" if v >= 0 else "C3" for v in shape])
        label = modal.labels[i] if i < len(modal.labels) else ""
        ax.set_ylabel(f"{modal.frequencies_hz[i]:.1f} Hz", fontsize="small")
        ax.set_title(f"mode {i}: {label}" if label else f"mode {i}", fontsize="small", loc="left")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylim(-1.15, 1.15)
        ax.grid(True, axis="y", alpha=0.3)
    axes[-1].set_xticks(x)
    axes[-1].set_xticklabels(dofs, rotation=60, ha="right", fontsize="small")
    fig.suptitle("mode shapes (normalised to the largest DOF)")
    fig.tight_layout()
    return fig


def plot_frf(fr: "FrequencyResponse", outputs: Union[None, str, Sequence[str]] = None, *,
             phase: bool = True, fig=None):
    """Bode-style magnitude (and phase) of frequency responses."""
    plt = _plt()
    names = _as_list(outputs, list(fr.outputs))
    if fig is None:
        fig = plt.figure(figsize=(8, 6 if phase else 3.5))
    axes = fig.subplots(2 if phase else 1, 1, sharex=True, squeeze=False)[:, 0]
    for name in names:
        h = fr[name]
        axes[0].loglog(fr.f, np.abs(h), label=name)
        if phase:
            axes[1].semilogx(fr.f, np.degrees(np.unwrap(np.angle(h))), label=name)
    axes[0].set_ylabel("|H|")
    axes[0].legend(fontsize="small")
    if phase:
        axes[1].set_ylabel("phase (deg)")
    axes[-1].set_xlabel("frequency (Hz)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    if fr.input:
        axes[0].set_title(f"input: {fr.input}")
    fig.tight_layout()
    return fig
