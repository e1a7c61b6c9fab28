"""Amplitude spectra of simulation results (one run, or several overlaid)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping, Optional, Sequence, Tuple, Union

from ._base import as_list, pyplot as _plt, unit as _unit

if TYPE_CHECKING:  # pragma: no cover
    from ..results import SimulationResult

__all__ = ["plot_spectrum", "plot_spectra_compare"]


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
    names = as_list(channels, [])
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
