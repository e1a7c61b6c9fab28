"""Sweep throughput: runs/s of 1 s testbed runs, 1 -> 2 worker speed-up, Dask overhead vs local.

    python benches/bench_sweep.py                 # 200 runs of 1 s at 20 kHz
    python benches/bench_sweep.py --runs 40       # quicker
    python benches/bench_sweep.py --method exponential

Goals: speed-up 1 -> 2 workers >= 1.8x; Dask (in-process LocalCluster, 2 workers, created before
the clock starts) within 10 % of local with 2 workers. Not a test: it prints numbers only.
"""
import argparse
import os
import shutil
import sys
import tempfile
import time

import empt

sw = sys.modules["empt.sweep"]


def spec(runs: int, duration: float, fs: float, method: str = "dopri5") -> dict:
    return {
        "base": {"preset": "testbed", "condition": "I",
                 "faults": [{"stage": 2, "gear": "annulus", "stiffness_drop": 0.0}]},
        "runs": runs, "seed": 1, "chunk_size": 4,
        "simulation": {"duration": duration, "fs": fs, "settle": 0.3 * duration, "method": method},
        "measurement": {"snr_db": 100.0},
        "detection": {"machine_harmonics": "testbed"},
        "parameters": [
            {"path": "stage2.faults[0].stiffness_drop", "kind": "uniform", "low": 0.0, "high": 3e7},
            {"path": "coupling2.stiffness", "kind": "normal", "mean": 54000.0, "std": 1000.0},
        ],
    }


def load() -> str:
    try:
        return f"load {os.getloadavg()[0]:.1f}"
    except OSError:  # pragma: no cover - not on every platform
        return ""


def timed(plan, **kw) -> float:
    print(f"  ({load()} before the run: other processes on the cores distort the speed-up)")
    out = tempfile.mkdtemp(prefix="empt-bench-sweep-")
    try:
        t0 = time.perf_counter()
        sw.sweep(plan, out, progress=False, **kw)
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--fs", type=float, default=20_000.0)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--method", default="dopri5", help="the runs' integrator (simulation.method)")
    a = ap.parse_args()
    plan = sw.SweepPlan(spec(a.runs, a.duration, a.fs, a.method))
    plan.kernel()  # validation outside the clock
    print(f"{a.runs} runs of {a.duration:g} s at {a.fs:g} Hz (testbed I, {a.method}), {os.cpu_count()} cores")
    t1 = timed(plan, workers=1)
    print(f"local, 1 worker : {t1:7.2f} s  {a.runs / t1:6.2f} runs/s")
    t2 = timed(plan, workers=2)
    print(f"local, 2 workers: {t2:7.2f} s  {a.runs / t2:6.2f} runs/s  speed-up {t1 / t2:.2f}x (goal >= 1.8x)")
    if not a.no_dask:
        from distributed import Client, LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            td = timed(plan, backend="dask", scheduler=client)
        print(f"dask, 2 workers : {td:7.2f} s  {a.runs / td:6.2f} runs/s  overhead vs local "
              f"{100 * (td / t2 - 1):+.1f} % (goal < 10 %)")


if __name__ == "__main__":
    main()
