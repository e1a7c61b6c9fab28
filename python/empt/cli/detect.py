"""``empt detect``: the resonance-residual indicators of a measured current record."""

from __future__ import annotations

import argparse
import os
from typing import Optional, Sequence

import numpy as np

from ..detect import TESTBED_MACHINE_HARMONICS, resonance_residual

__all__ = ["register", "add_detect_command"]


def _parse_columns(items: Optional[Sequence[str]]) -> Optional[dict]:
    if not items:
        return None
    out = {}
    for it in items:
        key, sep, val = it.partition("=")
        if not sep:
            raise argparse.ArgumentTypeError(f"--column expects ROLE=NAME, got {it!r}")
        out[key.strip()] = val.strip()
    return out


def add_detect_command(subparsers) -> argparse.ArgumentParser:
    """Add ``empt detect FILE --fs ... --band LO HI [--mesh-frequency ...] [--out DIR]``."""
    p = subparsers.add_parser(
        "detect",
        help="resonance-residual fault indicator of a measured current record",
        description="Read a current + angle record (CSV, NPZ, MAT, TDMS), print the resonance-residual "
        "and existing-method indicators and write PNG figures.",
    )
    p.add_argument("file", metavar="FILE")
    p.add_argument("--fs", type=float, default=None, help="sample rate, Hz (default: from a time column)")
    p.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), default=(400.0, 500.0))
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--mesh-frequency", type=float, help="mesh frequency, Hz at the nominal speed")
    g.add_argument("--mesh-order", type=float, help="mesh frequency as a shaft order")
    p.add_argument("--fault-frequency", type=float, default=None, help="f_GF, Hz at the nominal speed")
    p.add_argument("--pole-pairs", type=int, default=2)
    p.add_argument("--component", choices=("q", "d", "magnitude"), default="q")
    p.add_argument("--machine-harmonics", type=float, nargs="*", default=(), help="orders of f_e to zero")
    p.add_argument("--testbed-harmonics", action="store_true", help="zero the testbed's PMSM harmonics")
    p.add_argument("--n-mesh-harmonics", type=int, default=None)
    p.add_argument("--zero-width", type=int, default=1)
    p.add_argument("--column", action="append", metavar="ROLE=NAME",
                   help="column mapping, roles ia ib ic (or id iq), angle, time, tacho; repeatable")
    p.add_argument("--pulses-per-rev", type=int, default=1, help="tachometer pulses per revolution")
    p.add_argument("--start", type=float, default=None, metavar="S",
                   help="seconds dropped at the start of the record (a start-up transient)")
    p.add_argument("--period-revs", type=float, default=None, metavar="P",
                   help="gearbox period in revolutions of the measured shaft (4 for the testbed's "
                        "generator): whole-period window and the TSA indicator")
    p.add_argument("--comb-band", nargs=2, type=float, metavar=("LO", "HI"), default=None,
                   help="band of the fault-order comb statistic, Hz (default --band)")
    p.add_argument("--out", default=None, metavar="DIR", help="directory for PNG figures")
    p.set_defaults(func=_run_detect)
    return p


def _run_detect(args) -> int:
    from ..io import read_measurement

    m = read_measurement(args.file, columns=_parse_columns(args.column), fs=args.fs,
                         pulses_per_rev=args.pulses_per_rev)
    harm = list(args.machine_harmonics) + (list(TESTBED_MACHINE_HARMONICS) if args.testbed_harmonics else [])
    res = resonance_residual(
        m.current, m.angle, m.fs,
        mesh_frequency_hz=args.mesh_frequency, mesh_order=args.mesh_order,
        fault_frequency_hz=args.fault_frequency, band_hz=tuple(args.band),
        machine_harmonics=sorted(set(harm)), n_mesh_harmonics=args.n_mesh_harmonics,
        pole_pairs=args.pole_pairs, component=args.component, zero_width=args.zero_width,
        period_revs=args.period_revs, comb_band_hz=None if args.comb_band is None else tuple(args.comb_band),
        start=args.start,
    )
    p = res.params
    print(f"file               {args.file}")
    periods = (f", {p['n_periods']} periods of {p['period_revs']:g} revolutions"
               if p.get("period_revs") else "")
    print(f"nominal speed      {p['nominal_speed_hz'] * 60:.2f} rpm ({p['n_revs']} revolutions{periods})")
    print(f"mesh               {p['mesh_frequency_hz']:.3f} Hz (order {p['mesh_order']:.4f})")
    print(f"band               {p['band_hz'][0]:g}-{p['band_hz'][1]:g} Hz, component i_{p['component']}")
    print(f"sum A_GM           {float(np.sum(res.mesh_amplitudes)):.6g}")
    print(f"mesh harmonics     {', '.join(str(h) for h in res.mesh_harmonics_used)} in the sum of (5.18)")
    print(f"FI (5.18)          {res.fi:.6g}")
    print(f"FI on TSA          {res.fi_tsa:.6g}")
    if res.fi_existing is not None:
        print(f"FI existing        {res.fi_existing:.6g}")
    if res.comb_p_value is not None:
        print(f"fault-order comb   T = {res.comb_statistic:.4g} over {res.comb_lines} lines, "
              f"p = {res.comb_p_value:.3g} under noise alone")
    for w in res.warnings:
        print(f"note               {w}")
    if args.out:
        from matplotlib.figure import Figure

        os.makedirs(args.out, exist_ok=True)
        stem = os.path.splitext(os.path.basename(args.file))[0]
        fig = res.plot(fig=Figure(figsize=(9, 8)))
        path = os.path.join(args.out, f"{stem}_residual.png")
        fig.savefig(path, dpi=120)
        print(f"figure             {path}")
    return 0


register = add_detect_command
