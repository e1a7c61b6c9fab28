"""Figures of :mod:`empt.detect` (the resonance-residual result)."""
from __future__ import annotations

import numpy as np

__all__ = ["plot_result"]


def plot_result(res, fig=None, *, max_freq_hz=None):
    """Three panels: dq spectrum with band and mesh lines, zeroed/band-passed spectrum, r(t)."""
    if fig is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(9, 8))
    p = res.params
    lo, hi = p["band_hz"]
    fmax = max_freq_hz if max_freq_hz is not None else max(3.0 * hi, (p["n_mesh_harmonics"] + 0.5) * p["mesh_frequency_hz"])
    f, a = res.spectrum
    keep = (f > 0) & (f <= fmax)
    ax1, ax2, ax3 = fig.subplots(3, 1)
    ax1.semilogy(f[keep], np.maximum(a[keep], 1e-12), lw=0.6)
    ax1.axvspan(lo, hi, color="C1", alpha=0.2, label="band")
    for i in range(1, p["n_mesh_harmonics"] + 1):
        ax1.axvline(i * p["mesh_frequency_hz"], color="C3", lw=0.6, ls="--")
    ax1.set_title(f"i_{p['component']} spectrum (0-pk), at {p['nominal_speed_hz'] * 60:.1f} rpm")
    ax1.set_ylabel("amplitude (A)")
    ax1.legend(loc="upper right")
    fb, ab = res.filtered_spectrum
    band = (fb >= lo - 0.25 * (hi - lo)) & (fb <= hi + 0.25 * (hi - lo))
    ax2.plot(fb[band], ab[band], lw=0.8)
    ax2.set_ylabel("amplitude (A)")
    ax2.set_xlabel("frequency (Hz) = order x nominal shaft speed")
    ax2.set_title("after zeroing mesh/machine harmonics and band-pass")
    ax3.plot(res.time, res.residual_time, lw=0.6)
    ax3.set_xlabel("time (s)")
    ax3.set_ylabel("r (A)")
    ex = "" if res.fi_existing is None else f", existing {res.fi_existing:.3g}"
    ax3.set_title(f"residual: FI = {res.fi:.3g}{ex}")
    fig.tight_layout()
    return fig
