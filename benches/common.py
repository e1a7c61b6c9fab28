"""Shared pieces of the testbed benchmarks: the model, the converged reference, the error
measures, timing helpers and the machine description."""
from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import empt

FS = 50_000.0
FORCE = "stage2.ring_planet1.force"
CURRENT = "generator.i_abc"
CHANNELS = [FORCE, CURRENT]
BAND = (400.0, 500.0)
CACHE = Path(__file__).resolve().parent / "_cache"
RESULTS = Path(__file__).resolve().parent / "results"


def model():
    """The faulty testbed of the benchmark: condition I, annulus crack of 2e7 N/m on stage 2."""
    return empt.testbed("I", fault=empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7))


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical cores (shared), {platform.system()} {platform.release()}, Python {platform.python_version()}"


def band_spectrum(x, fs=FS, band=BAND):
    """Hann-windowed complex spectrum of x on the bins of `band`."""
    w = np.hanning(len(x))
    X = np.fft.rfft((x - x.mean()) * w)
    f = np.fft.rfftfreq(len(x), 1.0 / fs)
    sel = (f >= band[0]) & (f <= band[1])
    return X[sel]


def errors(force, i_a, ref):
    """(mesh-force RMS error over the reference's RMS ripple, generator-current spectrum error in
    the 400-500 Hz band relative to the reference's band content)."""
    n = min(len(force), len(ref["force"]))
    fr = ref["force"][:n]
    ef = np.sqrt(np.mean((force[:n] - fr) ** 2)) / np.std(fr)
    Xr = band_spectrum(ref["i_a"][:n])
    X = band_spectrum(i_a[:n])
    es = np.linalg.norm(X - Xr) / np.linalg.norm(Xr)
    return float(ef), float(es)


def run_empt(m, duration, method, rtol=None, dt=None, channels=CHANNELS, repeat=1):
    """Minimum wall time of `repeat` runs, the last result and its stats."""
    best = np.inf
    res = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        # from the steady operating point at t = 0, as the peers start (no pre-roll)
        res = empt.simulate(m, duration, FS, dt=dt, method=method, channels=channels, rtol=rtol, settle=0.0)
        best = min(best, time.perf_counter() - t0)
    return best, res


def reference(duration=1.0, refresh=False):
    """The converged reference: empt dopri5 at rtol 1e-11 (cached on disk)."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"reference_{duration:g}s.npz"
    if path.exists() and not refresh:
        d = np.load(path)
        return {k: d[k] for k in d.files}
    wall, res = run_empt(model(), duration, "dopri5", rtol=1e-11)
    out = {"force": np.asarray(res[FORCE]), "i_a": np.asarray(res[CURRENT])[:, 0],
           "wall": np.array(wall), "steps": np.array(res.stats["steps"])}
    np.savez(path, **out)
    return out


def save(name, payload):
    RESULTS.mkdir(exist_ok=True)
    payload = dict(payload, machine=machine())
    (RESULTS / f"{name}.json").write_text(json.dumps(payload, indent=1, default=float))


def save_figure(fig, path):
    """Lay out, write (at 90 dpi, making the folder) and close a matplotlib figure."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
