"""Benchmark (not a test): the whole resonance-residual pipeline on 2^20 samples beside one
``scipy.fft.rfft`` of the same length. Goal: pipeline <= 3x the rfft.

Run: python benches/bench_detect.py [--n 1048576] [--repeat 7]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.fft

import empt.detect as det

TAU = 2 * np.pi


def best(f, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2 ** 20)
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    fs, n = 50_000.0, a.n
    t = np.arange(n) / fs
    theta = TAU * (10.0 * t + 0.02 * 10.0 / (TAU * 0.5) * np.sin(TAU * 0.5 * t))  # 2 % drift
    q = -3.5 + 0.2 * np.cos(21 * theta) + 0.003 * np.cos(45 * theta) + 1e-3 * np.random.default_rng(0).standard_normal(n)
    th_e = 2 * theta
    cur = np.column_stack([-q * np.sin(th_e + s) for s in (0.0, -TAU / 3, TAU / 3)])
    x = np.ascontiguousarray(cur[:, 0])

    pipe = det.ResonanceResidual(fs, mesh_frequency_hz=210.0, fault_frequency_hz=10.0,
                                 machine_harmonics=det.TESTBED_MACHINE_HARMONICS)
    res = pipe(cur, theta)  # warm-up: plans the FFTs
    scipy.fft.rfft(x)
    # interleaved, so that both see the same machine (a shared VM's speed drifts over seconds)
    tp, tf = [], []
    for _ in range(a.repeat):
        tp.append(best(lambda: pipe(cur, theta), 1))
        tf.append(best(lambda: scipy.fft.rfft(x), 3))
    t_pipe, t_fft = min(tp), min(tf)
    paired = sorted(p / f for p, f in zip(tp, tf))
    print(f"n = {n}, resampled to {res.params['n_resampled']} "
          f"({res.params['n_revs']} rev x {res.params['samples_per_rev']}/rev)")
    print(f"pipeline (abc -> FI, planned)  {t_pipe * 1e3:8.2f} ms")
    print(f"scipy.fft.rfft                 {t_fft * 1e3:8.2f} ms")
    print(f"ratio                          {t_pipe / t_fft:8.2f}  (goal <= 3; of the best times)")
    print(f"paired ratios                  {paired[0]:.2f} / {paired[len(paired) // 2]:.2f} / {paired[-1]:.2f}"
          "  (min / median / max of the interleaved runs)")
    # the function keeps the plans of its last settings: its first call plans, the next reuse
    t0 = time.perf_counter()
    det.resonance_residual(cur, theta, fs, mesh_frequency_hz=210.0, band_hz=(401.0, 500.0))
    t_first = time.perf_counter() - t0
    t_once = best(lambda: det.resonance_residual(cur, theta, fs, mesh_frequency_hz=210.0), 3)
    print(f"resonance_residual, first call      {t_first * 1e3:8.2f} ms (plans)")
    print(f"resonance_residual, the calls after {t_once * 1e3:8.2f} ms (its last plans kept)")


if __name__ == "__main__":
    main()
