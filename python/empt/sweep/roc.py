"""ROC analysis of sweep results: :func:`roc`, :func:`auc_by`, :class:`RocCurve`."""
from __future__ import annotations

from typing import Any, Callable, Dict, NamedTuple, Optional, Sequence

import numpy as np

from ..errors import RocError

__all__ = ["roc", "auc_by", "RocCurve", "OperatingPoint"]


def _columns(table) -> Callable[[str], np.ndarray]:
    """Column getter for a pyarrow Table, a pandas DataFrame or a dict of arrays."""
    def get(name: str) -> np.ndarray:
        try:
            if hasattr(table, "column_names"):  # pyarrow
                if name not in table.column_names:
                    raise KeyError(name)
                col = table.column(name)
                return np.asarray(col.to_numpy(zero_copy_only=False))
            return np.asarray(table[name])
        except KeyError:
            names = list(getattr(table, "column_names", None) or list(table.keys()))
            raise RocError(f"no column {name!r}; columns: {', '.join(map(str, names))}",
                           field=name) from None
    return get


def _labels(get, n: int, label, positive) -> np.ndarray:
    if isinstance(label, str):
        lab = get(label)
    else:
        lab = np.asarray(label)
        if lab.shape != (n,):
            raise RocError(f"label has shape {lab.shape}, expected ({n},)", field="label")
    if positive is not None:
        return np.asarray([bool(positive(v)) for v in lab.tolist()])
    if lab.dtype == bool:
        return lab
    if lab.dtype.kind in "iuf":
        return np.nan_to_num(lab.astype(float), nan=0.0) > 0
    raise RocError("a non-numeric label needs positive=callable", field="label")


class OperatingPoint(NamedTuple):
    """A detector threshold and its rates (alarm when the indicator >= threshold)."""

    threshold: float
    tpr: float
    fpr: float


class RocCurve:
    """An ROC curve: ``fpr``, ``tpr`` and ``thresholds`` (alarm when indicator >= threshold,
    decreasing from +inf), and its ``auc``. Unpacks as ``fpr, tpr, thresholds = curve``."""

    def __init__(self, fpr, tpr, thresholds, auc, *, indicator="", n_positive=0, n_negative=0):
        self.fpr, self.tpr, self.thresholds = fpr, tpr, thresholds
        self.auc = float(auc)
        self.indicator, self.n_positive, self.n_negative = indicator, n_positive, n_negative

    def __iter__(self):
        return iter((self.fpr, self.tpr, self.thresholds))

    def __repr__(self) -> str:
        return (f"RocCurve({self.indicator!r}, auc={self.auc:.4f}, positives={self.n_positive}, "
                f"negatives={self.n_negative})")

    def threshold_at(self, false_alarm_rate: float) -> OperatingPoint:
        """The lowest threshold whose false-alarm rate is at most ``false_alarm_rate`` (the
        most sensitive detector within that rate)."""
        ok = np.nonzero(self.fpr <= false_alarm_rate + 1e-12)[0]
        k = int(ok[-1])
        return OperatingPoint(float(self.thresholds[k]), float(self.tpr[k]), float(self.fpr[k]))

    def plot(self, ax=None, **kw):
        """Draw the curve; see :func:`empt.plotting.roc.plot_roc_curve`. Returns the axes."""
        from ..plotting.roc import plot_roc_curve

        return plot_roc_curve(self, ax=ax, **kw)


def roc(table, indicator: str, label, *, positive: Optional[Callable[[Any], bool]] = None,
        mask=None) -> RocCurve:
    """ROC curve of an indicator for a binary label (e.g. faulty vs healthy).

    Parameters
    ----------
    table : pyarrow.Table, pandas.DataFrame or dict of arrays
        A sweep's results. Rows whose ``status`` is not ``"ok"`` or whose indicator is not
        finite are left out.
    indicator : str
        Column of scores; a larger value means "more faulty".
    label : str or array of bool
        Column (positive where > 0, e.g. the crack depth, or True) or the labels themselves.
    positive : callable, optional
        Maps a label value to True (faulty) / False.
    mask : array of bool, optional
        Restrict to these rows.

    Returns
    -------
    RocCurve
        ``fpr``, ``tpr``, ``thresholds`` (the first +inf: no alarm), ``auc`` (trapezoidal, ties
        counted half, = the Mann-Whitney probability that a positive outscores a negative).
    """
    get = _columns(table)
    score = get(indicator).astype(float)
    n = score.size
    pos = _labels(get, n, label, positive)
    keep = np.isfinite(score)
    try:
        status = get("status")
        keep &= status == "ok"
    except RocError:
        pass
    if mask is not None:
        keep &= np.asarray(mask, dtype=bool)
    score, pos = score[keep], pos[keep]
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if n_pos == 0 or n_neg == 0:
        raise RocError(f"ROC of {indicator!r} needs positives and negatives; got {n_pos} "
                       f"positive and {n_neg} negative runs", field=indicator)
    order = np.argsort(-score, kind="mergesort")
    s, p = score[order], pos[order]
    distinct = np.nonzero(np.diff(s))[0]
    last = np.r_[distinct, s.size - 1]
    tp = np.cumsum(p)[last]
    fp = np.cumsum(~p)[last]
    tpr = np.r_[0.0, tp / n_pos]
    fpr = np.r_[0.0, fp / n_neg]
    thresholds = np.r_[np.inf, s[last]]
    auc = float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2))
    return RocCurve(fpr, tpr, thresholds, auc, indicator=indicator, n_positive=n_pos,
                    n_negative=n_neg)


def auc_by(table, by: str, label, indicators: Sequence[str] = ("fi", "fi_existing"), *,
           positive=None) -> dict:
    """AUC of each indicator for each value of column ``by``.

    If ``by`` is the label column (fault severity), each severity's runs are the positives
    against every negative run; otherwise (speed, condition, SNR level) positives and negatives
    are both taken within the group. Returns ``{"by": values, indicator: aucs, ...}``.
    """
    get = _columns(table)
    key = get(by)
    n = key.size
    pos = _labels(get, n, label, positive)
    values = sorted(set(key.tolist()), key=lambda v: (isinstance(v, str), v))
    result: Dict[str, list] = {"by": [], **{i: [] for i in indicators}}
    same = isinstance(label, str) and label == by
    for v in values:
        group = key == v
        if same:
            if not pos[group].any():
                continue
            mask = group | ~pos
        else:
            mask = group
        result["by"].append(v)
        for ind in indicators:
            try:
                result[ind].append(roc(table, ind, pos, mask=mask).auc)
            except RocError:
                result[ind].append(float("nan"))
    return result
