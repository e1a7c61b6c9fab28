"""Benchmark of accuracy (not a test): FI from encoder counts against FI from the exact angle,
over a sweep of the speed-swing amplitude.

The record is the detection tests' synthetic one (``tests/test_detect.py::make_record``: 10
rev/s with a 0.5 Hz sinusoidal speed swing, 40 kHz, mesh order 21, 20 revolutions) read through
a 5000-count encoder (``floor(theta / Delta + offset) Delta``, 1.25 counts per sample). Prints
FI(counts) / FI(exact angle) per swing amplitude and phase offset of the count boundaries.

Run: python benches/encoder_drift.py [--drifts 0 0.04 21] [--offsets 0.3 0.7]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import empt.detect as det  # noqa: E402
from test_detect import TAU, make_record  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--drifts", type=float, nargs=3, default=[0.0, 0.04, 21], metavar=("FROM", "TO", "COUNT"))
    ap.add_argument("--offsets", type=float, nargs="+", default=[0.3, 0.7])
    ap.add_argument("--counts", type=int, default=5000)
    a = ap.parse_args()
    q = TAU / a.counts
    print("| swing | " + " | ".join(f"offset {o:g}" for o in a.offsets) + " |")
    print("|---|" + "---|" * len(a.offsets))
    ratios = []
    for drift in np.linspace(a.drifts[0], a.drifts[1], int(a.drifts[2])):
        cur, theta, fs, _, _ = make_record(n_revs=20, drift=drift)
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
