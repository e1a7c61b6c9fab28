"""``empt sweep``: a Monte Carlo fault sweep into a Parquet dataset (:mod:`empt.sweep`)."""

from __future__ import annotations

import time

import numpy as np

from ..plotting.roc import plot_roc
from ..sweep.roc import roc
from ..sweep.run import sweep

__all__ = ["register", "add_sweep_command"]


def add_sweep_command(subparsers) -> None:
    """Register ``empt sweep SPEC --out DIR [--workers N] [--backend dask --scheduler ADDR]
    [--resume]``."""
    p = subparsers.add_parser(
        "sweep", help="run a Monte Carlo fault sweep into a Parquet dataset",
        description="Run the sweep described by SPEC (TOML/JSON, docs/sweeps.md); one Parquet "
                    "part per chunk of runs in --out. Prints a summary and, with --label, the "
                    "ROC AUC of the indicators.")
    p.add_argument("spec", help="sweep description (.toml or .json)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--workers", type=int, help="local threads / LocalCluster workers")
    p.add_argument("--backend", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", help="Dask scheduler address (backend dask)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep in --out")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.add_argument("--label", help="column that marks faulty runs (> 0), for ROC AUCs")
    p.add_argument("--indicators", default="fi,fi_existing",
                   help="indicators for --label (default fi,fi_existing)")
    p.add_argument("--false-alarm", type=float, default=0.05,
                   help="false-alarm rate for the printed threshold (default 0.05)")
    p.add_argument("--plot", help="ROC figure (PNG) with --label")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args) -> int:
    t0 = time.monotonic()
    table = sweep(args.spec, args.out, workers=args.workers, backend=args.backend,
                  scheduler=args.scheduler, resume=args.resume, progress=args.progress)
    status = np.asarray(table.column("status").to_numpy(zero_copy_only=False))
    n_ok = int((status == "ok").sum())
    print(f"{table.num_rows} runs ({n_ok} ok, {table.num_rows - n_ok} errors) in "
          f"{time.monotonic() - t0:.1f} s -> {args.out}")
    if n_ok < table.num_rows:
        kinds = np.asarray(table.column("error_type").to_numpy(zero_copy_only=False))
        for k in sorted(set(kinds[status != "ok"].tolist())):
            print(f"  error {k}: {int((kinds == k).sum())} runs")
    if args.label:
        inds = [s.strip() for s in args.indicators.split(",") if s.strip()]
        for ind in inds:
            c = roc(table, ind, args.label)
            op = c.threshold_at(args.false_alarm)
            print(f"  {ind:>12}: AUC {c.auc:.3f}; at {args.false_alarm:.0%} false alarms "
                  f"threshold {op.threshold:.4g} detects {op.tpr:.0%}")
        if args.plot:
            ax = plot_roc(table, args.label, inds)
            ax.figure.savefig(args.plot, dpi=120)
            print(f"wrote {args.plot}")
    return 0


register = add_sweep_command
