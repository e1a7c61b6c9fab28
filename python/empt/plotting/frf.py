"""Bode-style plots of a :class:`~empt.FrequencyResponse`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence, Union

import numpy as np

from ._base import as_list, pyplot as _plt

if TYPE_CHECKING:  # pragma: no cover
    from ..results import FrequencyResponse

__all__ = ["plot_frf"]


def plot_frf(fr: "FrequencyResponse", outputs: Union[None, str, Sequence[str]] = None, *,
             phase: bool = True, fig=None):
    """Bode-style magnitude (and phase) of frequency responses."""
    plt = _plt()
    names = as_list(outputs, list(fr.outputs))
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
