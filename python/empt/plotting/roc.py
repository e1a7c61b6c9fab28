"""ROC figures of sweep results (:mod:`empt.sweep.roc`)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..sweep.roc import auc_by, roc
from ._base import pyplot

__all__ = ["plot_roc_curve", "plot_roc", "plot_auc_versus"]


def plot_roc_curve(curve, ax=None, **kw):
    """Draw one :class:`~empt.RocCurve`; returns the axes."""
    if ax is None:
        ax = pyplot().figure().add_subplot()
    ax.plot(curve.fpr, curve.tpr, drawstyle="steps-post",
            label=kw.pop("label", f"{curve.indicator} (AUC {curve.auc:.3f})"), **kw)
    ax.plot([0, 1], [0, 1], color="0.7", lw=0.8, ls=":")
    ax.set_xlabel("false-alarm rate")
    ax.set_ylabel("detection rate")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.legend(loc="lower right")
    return ax


def plot_roc(table, label, indicators: Sequence[str] = ("fi", "fi_existing"), *, ax=None,
             positive=None, mask=None):
    """ROC curves of several indicators (proposed FI vs existing) on one axes."""
    for ind in indicators:
        ax = plot_roc_curve(roc(table, ind, label, positive=positive, mask=mask), ax=ax)
    ax.set_title("ROC: " + " vs ".join(indicators))
    return ax


def plot_auc_versus(table, by: str, label, indicators: Sequence[str] = ("fi", "fi_existing"), *,
                    ax=None, positive=None):
    """AUC of each indicator against column ``by`` (fault severity, speed, SNR, condition)."""
    res = auc_by(table, by, label, indicators, positive=positive)
    if ax is None:
        ax = pyplot().figure().add_subplot()
    xs = res["by"]
    numeric = all(isinstance(x, (int, float, np.floating, np.integer)) for x in xs)
    pos = xs if numeric else list(range(len(xs)))
    for ind in indicators:
        ax.plot(pos, res[ind], marker="o", label=ind)
    if not numeric:
        ax.set_xticks(pos)
        ax.set_xticklabels([str(x) for x in xs])
    ax.set_xlabel(by)
    ax.set_ylabel("AUC")
    ax.set_ylim(0.4, 1.02)
    ax.legend()
    return ax
