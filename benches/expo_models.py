"""Benchmark (not a test): the exponential method against the explicit methods on the other
benchmark models, side by side in one run.

- the chains of ``benches.peers.chain_model`` (2, 4, 8 and 16 planetary stages, 50 kHz
  ``generator.i_abc``, rtol 1e-3): the cost of a long run (ms per simulated second, from runs of
  0.5 s and 1.5 s) and the bases the exponential method makes;
- the gear-rattle rig (backlash, pulsating engine torque; 0.5 s at 20 kHz): wall time, steps and
  the error against DOPRI5 at rtol 1e-11, so the two methods compare at equal error.

Prints both tables and draws them into docs/figures/expo_models.png (cost per simulated second
against the DOFs; wall time against the wheel-speed error).

Run: python benches/expo_models.py [--repeat 3] [--pairs 1 2 4 8] [--no-plot]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import empt  # noqa: E402
from benches.common import save_figure  # noqa: E402
from benches.peers import chain_model  # noqa: E402
from empt.rattle import rattle_rig  # noqa: E402


def best(m, duration, fs, method, rtol, channels, repeat):
    t_best, res = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = empt.simulate(m, duration, fs, method=method, rtol=rtol, channels=channels, settle=0.0)
        t_best = min(t_best, time.perf_counter() - t0)
    return t_best, res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pairs", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--no-plot", action="store_true")
    a = ap.parse_args()
    chains, rattle = [], []
    print("| chain | tsit5 ms per simulated s | exponential ms per simulated s | exponential bases | exponential 0.5 s run (ms) |")
    print("|---|---|---|---|---|")
    for pairs in a.pairs:
        m = chain_model(pairs)
        cost = {}
        for method in ("tsit5", "exponential"):
            t1, _ = best(m, 0.5, 50_000.0, method, 1e-3, ["generator.i_abc"], a.repeat)
            t2, r2 = best(m, 1.5, 50_000.0, method, 1e-3, ["generator.i_abc"], a.repeat)
            cost[method] = ((t2 - t1) * 1e3, t1 * 1e3, r2.stats.get("jacobians", 0))
        chains.append((len(m.summary()["dofs"]), cost["tsit5"][0], cost["exponential"][0]))
        print(f"| {2 * pairs} stages | {cost['tsit5'][0]:.1f} | {cost['exponential'][0]:.1f} | "
              f"{cost['exponential'][2]} | {cost['exponential'][1]:.0f} |", flush=True)
    print()
    # the rattle rig at equal error: each method's error against DOPRI5 at rtol 1e-11 (the
    # wheel speed's and the mesh force's largest deviation over their peak-to-peak)
    rig = rattle_rig()
    names = ["gears.wheel.speed", "gears.mesh.force"]
    ref = empt.simulate(rig, 0.5, 20_000.0, method="dopri5", rtol=1e-11, channels=names, settle=0.0)

    def err(res, name):
        r = ref[name]
        return float(np.max(np.abs(res[name] - r)) / np.ptp(r))

    print("| rattle rig, 0.5 s at 20 kHz | wall (ms) | steps | wheel-speed error | mesh-force error |")
    print("|---|---|---|---|---|")
    for method in ("dopri5", "exponential"):
        for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
            t, r = best(rig, 0.5, 20_000.0, method, rtol, names, a.repeat)
            rattle.append((method, rtol, t * 1e3, err(r, names[0])))
            print(f"| {method} rtol {rtol:g} | {t * 1e3:.1f} | {r.stats['steps']} | {err(r, names[0]):.1e} | "
                  f"{err(r, names[1]):.1e} |", flush=True)
    if not a.no_plot:
        plot(chains, rattle, Path(__file__).resolve().parent.parent / "docs" / "figures" / "expo_models.png")


def plot(chains, rattle, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    if chains:
        d = [c[0] for c in chains]
        ax1.loglog(d, [c[1] for c in chains], "s--", label="tsit5")
        ax1.loglog(d, [c[2] for c in chains], "o-", lw=2, label="exponential")
        ax1.set_xticks(d, [str(x) for x in d])
        ax1.minorticks_off()
        ax1.set_xlabel("DOFs of the chain (2, 4, 8, 16 planetary stages)")
        ax1.set_ylabel("ms per simulated second (50 kHz i_abc, rtol 1e-3)")
        ax1.set_title("Chains of planetary stages: cost against size", fontsize=9)
        ax1.grid(True, which="both", alpha=0.3)
        ax1.legend(fontsize=8)
    for method, style in (("dopri5", "s--"), ("exponential", "o-")):
        rr = [r for r in rattle if r[0] == method]
        ax2.loglog([r[3] for r in rr], [r[2] for r in rr], style, lw=2 if method == "exponential" else 1, label=method)
        for r in rr:
            ax2.annotate(f"{r[1]:.0e}", (r[3], r[2]), textcoords="offset points",
                         xytext=(4, 4) if method == "exponential" else (4, -11), fontsize=7)
    ax2.set_xlabel("wheel-speed error: max deviation / peak-to-peak")
    ax2.set_ylabel("wall time for 0.5 s at 20 kHz (ms)")
    ax2.set_title("Gear-rattle rig: work-precision (labels: rtol)", fontsize=9)
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=8)
    save_figure(fig, path)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
