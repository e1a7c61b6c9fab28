"""Wall time and accuracy of the cracked testbed, 1 s at 50 kHz output, empt methods only.

    python benches/quick_speed.py

Reference: dopri5 at rtol 1e-10. Error: mesh-force RMS error over the force's peak-to-peak ripple,
and the relative error of the generator i_q spectrum in 400-500 Hz. Minimum of 3 runs.
"""
import time

import numpy as np

import empt

FS, D = 50_000.0, 1.0
CH = ["stage2.ring_planet1.force", "generator.i_q", "generator.i_abc", "generator.encoder"]


def band(x):
    x = x[int(0.1 * FS):]
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), 1 / FS)
    return X[(f >= 400) & (f <= 500)]


def main():
    m = empt.testbed("I", fault=empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7))
    ref = empt.simulate(m, D, FS, method="dopri5", rtol=1e-10, channels=CH)
    f0 = ref[CH[0]][int(0.1 * FS):]
    ripple = np.ptp(f0)
    b0 = band(ref[CH[1]])
    print(f"| method | wall (s) per simulated s | x real time | force error / ripple | 400-500 Hz error | steps |")
    print("|---|---|---|---|---|---|")
    for meth, kw in [("dopri5", dict(rtol=1e-3)), ("dopri5", dict(rtol=1e-4)), ("dopri5", dict(rtol=1e-6)),
                     ("galpha", dict(dt=2e-5)), ("galpha", dict(dt=5e-6))]:
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            r = empt.simulate(m, D, FS, method=meth, channels=CH, **kw)
            best = min(best, time.perf_counter() - t0)
        e = np.sqrt(np.mean((r[CH[0]][int(0.1 * FS):] - f0) ** 2)) / ripple
        eb = np.linalg.norm(band(r[CH[1]]) - b0) / np.linalg.norm(b0)
        print(f"| {meth} {kw} | {best / D:.3f} | {D / best:.1f} | {e:.1e} | {eb:.1e} | {r.stats['steps']} |")


if __name__ == "__main__":
    main()
