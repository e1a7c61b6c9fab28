"""Benchmark of accuracy (not a test): FI from encoder counts against FI from the exact angle,
over a sweep of the speed-swing amplitude.

The record is the detection tests' synthetic one (``tests/test_detect.py::make_record``: 10
rev/s with a 0.5 Hz sinusoidal speed swing, 40 kHz, mesh order 21, 20 revolutions) read through
a 5000-count encoder (``floor(theta / Delta + offset) Delta``, 1.25 counts per sample). Prints
FI(counts) / FI(exact angle) per swing amplitude and phase offset of the count boundaries.

``--fs`` changes the sample rate (50000: one count per sample at 5000 counts), ``--counts``
the encoder; ``--runups`` reads instead linear run-ups (9 -> 11 and 8 -> 12 rev/s over 2 s) and a
2 Hz speed swing of 1 % with the same mesh and fault lines.

Run: python benches/encoder_drift.py [--drifts 0 0.04 21] [--offsets 0.3 0.7] [--counts 5000]
[--fs 40000] [--runups]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import empt.detect as det  # noqa: E402
from test_detect import TAU, make_record, park_inverse  # noqa: E402


def runup_record(fs, f0, f1, duration, swing_hz=0.0, swing=0.0, seed=3):
    """make_record's current lines on a linear run-up from f0 to f1 rev/s (plus an optional
    sinusoidal speed swing of relative amplitude `swing` at `swing_hz`)."""
    t = np.arange(int(duration * fs)) / fs
    theta = TAU * (f0 * t + 0.5 * (f1 - f0) / duration * t * t)
    if swing_hz:
        theta = theta + swing * f0 / swing_hz * np.sin(TAU * swing_hz * t)
    rng = np.random.default_rng(seed)
    q = (-3.53 + 0.2 * np.cos(21 * theta) + 0.05 * np.cos(42 * theta + 0.3) + 0.02 * np.cos(63 * theta)
         + 0.003 * np.cos(44 * theta) + 0.002 * np.cos(45 * theta + 1.0) + 2e-4 * rng.standard_normal(t.size))
    d = -3.96 + 0.01 * np.cos(21 * theta)
    return park_inverse(d, q, 2 * theta), theta, fs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--drifts", type=float, nargs=3, default=[0.0, 0.04, 21], metavar=("FROM", "TO", "COUNT"))
    ap.add_argument("--offsets", type=float, nargs="+", default=[0.3, 0.7])
    ap.add_argument("--counts", type=int, default=5000)
    ap.add_argument("--fs", type=float, default=40_000.0)
    ap.add_argument("--runups", action="store_true")
    a = ap.parse_args()
    q = TAU / a.counts
    if a.runups:
        print("| record | " + " | ".join(f"offset {o:g}" for o in a.offsets) + " |")
        print("|---|" + "---|" * len(a.offsets))
        for label, args in (("run-up 9 -> 11 rev/s", (9.0, 11.0, 2.0)), ("run-up 8 -> 12 rev/s", (8.0, 12.0, 2.0)),
                            ("2 Hz swing of 1 %", (10.0, 10.0, 2.0, 2.0, 0.01))):
            cur, theta, fs = runup_record(a.fs, *args)
            exact = det.resonance_residual(cur, theta, fs, mesh_order=21, period_revs=1).fi
            row = [det.resonance_residual(cur, np.floor(theta / q + o) * q, fs, mesh_order=21, period_revs=1).fi / exact
                   for o in a.offsets]
            print(f"| {label} | " + " | ".join(f"{r:.4f}" for r in row) + " |", flush=True)
        return
    print("| swing | " + " | ".join(f"offset {o:g}" for o in a.offsets) + " |")
    print("|---|" + "---|" * len(a.offsets))
    ratios = []
    for drift in np.linspace(a.drifts[0], a.drifts[1], int(a.drifts[2])):
        cur, theta, fs, _, _ = make_record(n_revs=20, drift=drift, fs=a.fs)
        exact = det.resonance_residual(cur, theta, fs, mesh_order=21, period_revs=1).fi
        row = []
        for o in a.offsets:
            enc = np.floor(theta / q + o) * q
            row.append(det.resonance_residual(cur, enc, fs, mesh_order=21, period_revs=1).fi / exact)
        ratios.extend(row)
        print(f"| {drift:.4f} | " + " | ".join(f"{r:.4f}" for r in row) + " |", flush=True)
    r = np.array(ratios)
    print(f"\nFI(counts) / FI(exact): {r.min():.4f} .. {r.max():.4f}, median {np.median(r):.4f}")


if __name__ == "__main__":
    main()
