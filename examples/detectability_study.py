"""How big a crack can a current sensor see? The testbed's 2e7 N/m annulus crack against sensor
noise (1e-6 and 1e-5 A/sqrt(Hz)) and record length (0.8, 3.2, 12.8 s), every detector.

    python examples/detectability_study.py      # about 3.5 minutes on 2 cores

Prints the d' / AUC / smallest-detectable-drop table and writes docs/figures/detectability.png.
"""
import time

import matplotlib

import empt

matplotlib.use("Agg")

start = time.perf_counter()
result = empt.detectability(
    empt.testbed("I"), empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7),
    noise_density=[1e-6, 1e-5], durations=(0.8, 3.2, 12.8), fs=10_000.0, trials=30, seed=1)
print(result.table())
print(f"wall {time.perf_counter() - start:.0f} s")
result.plot().savefig("docs/figures/detectability.png", dpi=110)
