"""Time waveforms of a :class:`~empt.SimulationResult`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Sequence, Union

from ._base import as_list, default_channels, pyplot as _plt, unit as _unit

if TYPE_CHECKING:  # pragma: no cover
    from ..results import SimulationResult

__all__ = ["plot_time"]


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
    names = as_list(channels, default_channels(res))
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
