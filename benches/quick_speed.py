"""Wall time and accuracy of the cracked testbed, 1 s at 50 kHz output, empt methods only.

    python benches/quick_speed.py [--repeat 3]

Reference: dopri5 at rtol 1e-10. Error: mesh-force RMS error over the force's peak-to-peak ripple,
the relative error of the generator i_q spectrum in 400-500 Hz, and the relative change of the
resonance-residual FI (5.18) of `generator.i_abc` with `generator.encoder`. Every method runs
once per round, the rounds interleaved; the minimum over the rounds is reported. The last
table splits the cost of a long run (the difference of 6 s and 1 s runs) into the steps (fs =
1 kHz, one channel) and the output samples (the difference at 50 kHz), for the exponential
method and for dopri5.
"""
import argparse
import time

import numpy as np

import empt

FS, D = 50_000.0, 1.0
CH = ["stage2.ring_planet1.force", "generator.i_q", "generator.i_abc", "generator.encoder"]
METHODS = [("dopri5", dict(rtol=1e-3)), ("dopri5", dict(rtol=1e-4)), ("dopri5", dict(rtol=1e-6)),
           ("tsit5", dict(rtol=1e-3)), ("exponential", dict(rtol=1e-3)), ("exponential", dict(rtol=1e-6)),
           ("galpha", dict(dt=2e-5)), ("galpha", dict(dt=5e-6))]


def band(x):
    x = x[int(0.1 * FS):]
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), 1 / FS)
    return X[(f >= 400) & (f <= 500)]


def fi(m, r):
    op = m.operating_point
    return empt.resonance_residual(r["generator.i_abc"], r["generator.encoder"], FS,
                                   mesh_frequency_hz=op["stage2.mesh_frequency_hz"],
                                   fault_frequency_hz=op["stage2.fault_frequency_hz"]).fi


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    m = empt.testbed("I", fault=empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7))
    ref = empt.simulate(m, D, FS, method="dopri5", rtol=1e-10, channels=CH)
    f0 = ref[CH[0]][int(0.1 * FS):]
    ripple = np.ptp(f0)
    b0 = band(ref[CH[1]])
    fi0 = fi(m, ref)
    best = [np.inf] * len(METHODS)
    runs = [None] * len(METHODS)
    for _ in range(args.repeat):
        for i, (meth, kw) in enumerate(METHODS):
            t0 = time.perf_counter()
            runs[i] = empt.simulate(m, D, FS, method=meth, channels=CH, **kw)
            best[i] = min(best[i], time.perf_counter() - t0)
    print(f"reference FI = {fi0:.6g}")
    print("| method | wall (s) per simulated s | x real time | force error / ripple | 400-500 Hz error "
          "| FI change | steps |")
    print("|---|---|---|---|---|---|---|")
    for (meth, kw), w, r in zip(METHODS, best, runs):
        e = np.sqrt(np.mean((r[CH[0]][int(0.1 * FS):] - f0) ** 2)) / ripple
        eb = np.linalg.norm(band(r[CH[1]]) - b0) / np.linalg.norm(b0)
        dfi = abs(fi(m, r) - fi0) / abs(fi0)
        print(f"| {meth} {kw} | {w / D:.4f} | {D / w:.1f} | {e:.1e} | {eb:.1e} | {dfi:.1e} | {r.stats['steps']} |")
    # the cost of a long run, split into the steps and the output samples, for the exponential
    # method and (for the samples' own cost on the same channels) dopri5
    print()
    print("| rtol 1e-3, ms per simulated s | steps only (1 kHz, generator.speed) "
          "| with 50 kHz i_abc + encoder | the 50,000 output samples |")
    print("|---|---|---|---|")
    for meth in ("exponential", "dopri5"):
        split = []
        for fs, ch in [(1000.0, ["generator.speed"]), (FS, ["generator.i_abc", "generator.encoder"])]:
            w = {}
            for d in (1.0, 6.0):
                w[d] = min(_timed(lambda: empt.simulate(m, d, fs, method=meth, rtol=1e-3, channels=ch,
                                                        settle=0.0)) for _ in range(args.repeat))
            split.append((w[6.0] - w[1.0]) / 5.0)
        print(f"| {meth} | {split[0] * 1e3:.2f} | {split[1] * 1e3:.2f} | {(split[1] - split[0]) * 1e3:.2f} |")


def _timed(f):
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
