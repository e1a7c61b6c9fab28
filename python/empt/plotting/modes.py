"""Mode shapes of a :class:`~empt.ModalResult`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from ._base import pyplot as _plt

if TYPE_CHECKING:  # pragma: no cover
    from ..results import ModalResult

__all__ = ["plot_modes"]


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
