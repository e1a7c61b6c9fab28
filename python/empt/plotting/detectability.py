"""Detectability figure (:mod:`empt.detectability`): d' against record length, smallest drop."""

from __future__ import annotations

import numpy as np

from ._base import pyplot

__all__ = ["plot_detectability"]

_LABELS = {"ideal": "ideal (known signature)", "fi": "FI (5.18)", "fi_tsa": "FI on TSA",
           "comb": "fault-order comb (resonance band)",
           "comb_low": "fault-order comb (low band)", "matched": "matched filter"}


def plot_detectability(res, fig=None):
    """Two panels: d' vs record length (log-log, each detector, each noise level; the
    threshold dashed), and the smallest detectable stiffness drop (N/m) vs record length."""
    plt = pyplot()
    if fig is None:
        fig = plt.figure(figsize=(10, 4.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    names = ("ideal",) + res.detectors
    colors = {k: f"C{i}" for i, k in enumerate(names)}
    styles = ["-", "--", ":", "-."]
    unit = "dB" if res.noise_kind == "snr_db" else "A/√Hz"
    for i, nz in enumerate(res.noise):
        ls = styles[i % len(styles)]
        for k in names:
            lab = _LABELS.get(k, k) if i == 0 else None
            d = np.clip(res.d_prime[k][i], 1e-3, None)
            ax1.loglog(res.durations, d, ls, marker="o", ms=3, color=colors[k], label=lab)
            ax2.loglog(res.durations, res.min_detectable_drop[k][i], ls, marker="o", ms=3, color=colors[k])
    ax1.axhline(res.d_prime_threshold, color="0.4", lw=0.8, ls="--")
    ax1.set_xlabel("record length (s)")
    ax1.set_ylabel("d′ (separation, healthy vs faulty)")
    ax1.set_title(f"d′ over {res.trials} noise draws; dashed: d′ = {res.d_prime_threshold:g}")
    ax2.axhline(res.stiffness_drop, color="0.4", lw=0.8, ls=":")
    ax2.set_xlabel("record length (s)")
    ax2.set_ylabel("smallest detectable stiffness drop (N/m)")
    noise_txt = ", ".join(f"{n:g}" for n in res.noise)
    ax2.set_title(f"at d′ = {res.d_prime_threshold:g}; noise {noise_txt} {unit} "
                  f"({'-, --, :, -.'[:3 * len(res.noise) - 1]})")
    ax1.legend(fontsize=8, loc="best")
    fig.suptitle(f"Detectability of a {res.stiffness_drop:.3g} N/m tooth fault, fs {res.fs:g} Hz")
    return fig
