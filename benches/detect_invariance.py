"""Benchmark of accuracy (not a test): the README record's indicators under a 1e-9 change of the
sample rate and on other angle grids.

The record is the README snippet's: the cracked testbed, 4 s at 50 kHz, phase currents with the
encoder angle, one carrier revolution (4 generator revolutions) per period. Prints FI, fi_tsa
and fi_existing, then the relative change of each with fs x (1 +- 1e-9) and with
samples_per_rev 256, 512, 1024 and 4096 against the default grid, and the healthy record's FI.

Run: python benches/detect_invariance.py
"""
from __future__ import annotations

import empt


def main():
    model = empt.testbed("I", fault=empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7))
    res = empt.simulate(model, duration=4.0, fs=50_000)
    cur, enc = res["generator.i_abc"], res["generator.encoder"]
    kw = dict(mesh_frequency_hz=210.0, fault_frequency_hz=10.0, period_revs=4)
    ref = empt.resonance_residual(cur, enc, res.fs, **kw)
    print(f"cracked: FI {ref.fi:.6g}, fi_tsa {ref.fi_tsa:.6g}, fi_existing {ref.fi_existing:.6g} "
          f"(grid {ref.params['samples_per_rev']} per rev)")

    def change(r):
        return (f"FI {abs(r.fi / ref.fi - 1):.1e}, fi_tsa {abs(r.fi_tsa / ref.fi_tsa - 1):.1e}, "
                f"fi_existing {abs(r.fi_existing / ref.fi_existing - 1):.1e}")

    for f in (1 + 1e-9, 1 - 1e-9):
        print(f"fs x {f:.9f}: relative change {change(empt.resonance_residual(cur, enc, res.fs * f, **kw))}")
    for p in (256, 512, 1024, 4096):
        r = empt.resonance_residual(cur, enc, res.fs, samples_per_rev=p, **kw)
        print(f"samples_per_rev {p}: relative change {change(r)}")
    h = empt.simulate(empt.testbed("I"), duration=4.0, fs=50_000)
    print(f"healthy: FI {empt.resonance_residual(h['generator.i_abc'], h['generator.encoder'], h.fs, **kw).fi:.3g}")


if __name__ == "__main__":
    main()
