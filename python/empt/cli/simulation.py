"""Commands on one model: ``demo``, ``simulate``, ``modes``, ``info``."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional

from ..detect import gearbox_period_revs, resonance_residual
from ..model import METHODS, ToothFault
from ..plotting import plot_spectra_compare
from ..presets import testbed
from ..run import modes, simulate
from ._common import (SCENARIO_HELP, add_run_options, channels_arg, close, model_from_arg,
                      parse_assignment)

__all__ = ["register", "cmd_demo", "cmd_simulate", "cmd_modes", "cmd_info", "DEMO_CHANNELS"]

# Channels the demo keeps (of those the model has): what the figures and the indicator need.
DEMO_CHANNELS = ("t", "motor.speed", "generator.speed", "generator.theta", "generator.encoder",
                 "generator.i_abc", "generator.i_d", "generator.i_q", "generator.torque",
                 "coupling2.torque")


def register(subparsers) -> None:
    """Add ``demo``, ``simulate``, ``modes`` and ``info``."""
    p = subparsers.add_parser(
        "demo", help="simulate the thesis testbed healthy and with a cracked annulus tooth",
        description="Testbed condition I (600 rpm, 12.1 N.m), healthy and with an annulus tooth "
                    "fault on stage 2 (stiffness drop 2e7 N/m): natural frequencies, the two-mass "
                    "resonance, fault indicators (resonance residual) and "
                    "figures.")
    p.add_argument("--duration", type=float, default=4.0, help="simulated time, s (default 4)")
    p.add_argument("--fs", type=float, default=50_000.0,
                   help="output sample rate, Hz (default 50000)")
    p.add_argument("--out", default="empt-demo", help="output directory (default empt-demo/)")
    p.add_argument("--condition", default="I", choices=("I", "II", "III"),
                   help="operating condition of Table 5.4 (default I)")
    p.add_argument("--stiffness-drop", type=float, default=2e7,
                   help="fault stiffness drop, N/m (default 2e7)")
    p.add_argument("--settle", type=float, default=0.0,
                   help="time left out at the start of spectra and indicators, s (default 0: "
                        "simulated records start settled)")
    p.add_argument("--method", choices=METHODS, help="integrator")
    p.add_argument("--dt", type=float, help="integration step, s")
    p.add_argument("--save", action="store_true", help="also write healthy.npz and faulty.npz")
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress bar")
    p.set_defaults(func=cmd_demo)

    p = subparsers.add_parser("simulate", help="run a scenario and save the result (.npz)",
                       description="Run a scenario TOML (or a preset: 'testbed', 'testbed:II') "
                                   "and save every channel to an .npz, with a waveform PNG.")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("-o", "--output", default="run.npz", help="result file (default run.npz)")
    add_run_options(p, defaults_note="default: the scenario's [simulation]")
    p.add_argument("--channels", help="comma-separated output channels (default: the core's)")
    p.add_argument("--set", dest="assignments", action="append", type=parse_assignment,
                   default=[], metavar="PATH=VALUE",
                   help="override a parameter, e.g. --set coupling2.stiffness=6e4 (repeatable)")
    p.add_argument("--plot", nargs="?", const="", default="",
                   help="waveform PNG (default: next to the output, .png)")
    p.add_argument("--no-plot", dest="plot", action="store_const", const=None,
                   help="no figure")
    p.set_defaults(func=cmd_simulate)

    p = subparsers.add_parser("modes", help="natural frequencies and mode shapes of a scenario",
                       description="Print the natural frequencies (mean mesh stiffness), the "
                                   "two-mass reduction, and write a mode-shape PNG.")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--set", dest="assignments", action="append", type=parse_assignment,
                   default=[], metavar="PATH=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--png", help="mode-shape figure (default: <scenario>-modes.png)")
    p.add_argument("--no-plot", dest="png", action="store_const", const="",
                   help="no figure")
    p.set_defaults(func=cmd_modes)

    p = subparsers.add_parser("info", help="validate a scenario and print what the core derives",
                       description="Components, DOFs, operating point (load resistance, mesh "
                                   "and fault frequencies) and channels of a scenario.")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--set", dest="assignments", action="append", type=parse_assignment,
                   default=[], metavar="PATH=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--toml", action="store_true", help="print the resolved scenario TOML")
    p.set_defaults(func=cmd_info)


def cmd_info(args) -> int:
    model = model_from_arg(args.scenario, args.assignments)
    if args.toml:
        print(model.to_toml(), end="")
        return 0
    print(model.summary())
    return 0


def cmd_modes(args) -> int:
    model = model_from_arg(args.scenario, args.assignments)
    modal = modes(model)
    print(f"modes of {model.name or args.scenario!r} (mean mesh stiffness)")
    print(modal.table())
    png = args.png
    if png is None:
        png = f"{Path(args.scenario).stem.split(':')[0]}-modes.png"
    if png:
        fig = modal.plot()
        fig.savefig(png, dpi=120)
        close(fig)
        print(f"wrote {png}")
    return 0


def cmd_simulate(args) -> int:
    model = model_from_arg(args.scenario, args.assignments)
    res = simulate(model, args.duration, args.fs, dt=args.dt, method=args.method,
                   channels=channels_arg(args.channels), rtol=args.rtol,
                   progress=args.progress or None)
    res.save(args.output)
    print(f"wrote {args.output}: {res}")
    if args.plot is not None:
        png = args.plot or str(Path(args.output).with_suffix(".png"))
        fig = res.plot()
        fig.savefig(png, dpi=120)
        close(fig)
        print(f"wrote {png}")
    return 0


def _demo_channels(model) -> Optional[List[str]]:
    try:
        available = set(model.summary().get("channels") or [])
    except NotImplementedError:
        return None
    chosen = [c for c in DEMO_CHANNELS if c != "t" and c in available]
    return chosen or None


def _indicator(res, op: Dict[str, Any], settle: float, stage: str = "stage2"):
    """Resonance-residual indicators of a run, or None without the generator's current and
    angle channels."""
    part = res.window(settle)
    angle_channel = next((c for c in ("generator.encoder", "generator.theta") if c in part), None)
    if "generator.i_abc" not in part or angle_channel is None:
        return None
    current = part["generator.i_abc"]
    angle = part[angle_channel]  # the measured (quantised) rotor angle, as on the testbed
    kwargs: Dict[str, Any] = {}
    if f"{stage}.mesh_frequency_hz" in op:
        kwargs["mesh_frequency_hz"] = op[f"{stage}.mesh_frequency_hz"]
    if f"{stage}.fault_frequency_hz" in op:
        kwargs["fault_frequency_hz"] = op[f"{stage}.fault_frequency_hz"]
    if f"{stage}.period_s" in op and "generator.speed_rpm" in op:
        # whole carrier revolutions
        kwargs["period_revs"] = gearbox_period_revs(op, stage)
    return resonance_residual(current, angle, res.fs, **kwargs)


#: alarm when the cracked run's FI exceeds this multiple of the healthy run's (the thesis's
#: measured faulty/healthy ratios of FI were 1.35-1.71, Table 5.5)
DEMO_ALARM_RATIO = 2.0


def cmd_demo(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fault = ToothFault(stage=2, gear="annulus", stiffness_drop=args.stiffness_drop)
    healthy = testbed(args.condition)
    faulty = testbed(args.condition, fault=fault)

    summary = healthy.summary()
    op = dict(summary.get("operating_point") or {})
    print(summary)
    print()

    modal = modes(healthy)
    print("natural frequencies (mean mesh stiffness):")
    print(modal.table())
    f_n = modal.two_mass.get("f_n_hz")
    if f_n is not None:
        print(f"\ntwo-mass gearbox-generator resonance f_N (5.9): {f_n:.1f} Hz "
              f"(thesis: 449 Hz simulated, 446 Hz measured)")
    fig = modal.plot()
    fig.savefig(out / "mode_shapes.png", dpi=120)
    close(fig)

    channels = _demo_channels(healthy)
    runs = {}
    for label, model in (("healthy", healthy), ("faulty", faulty)):
        print(f"\nsimulating {label}: {args.duration:g} s at {args.fs:g} Hz ...", flush=True)
        res = simulate(model, args.duration, args.fs, dt=args.dt, method=args.method,
                       channels=channels, progress=args.progress or None)
        print(f"  {res}  ({res.options.get('wall_time', float('nan')):.1f} s wall)")
        runs[label] = res
        if args.save:
            res.save(out / f"{label}.npz")

    ind = {label: _indicator(res, op, args.settle) for label, res in runs.items()}
    if ind["healthy"] is not None and ind["faulty"] is not None:
        h, f = ind["healthy"], ind["faulty"]
        p = h.params
        print("\nfault indicators (resonance residual, 400-500 Hz band):")
        print("  FI (5.18) is the peak-to-peak of the generator's i_q after the mesh lines are removed and")
        print("  only the gearbox-generator resonance band is kept, over the sum of the first mesh-harmonic")
        print("  amplitudes; FI on TSA is the same on the average over whole carrier revolutions; 'existing'")
        print("  is the fault-frequency line over the same sum.")
        periods = f", {p['n_periods']} carrier revolutions" if p.get("n_periods") else ""
        print(f"  window: {p['n_revs']} generator revolutions{periods}, records start settled"
              f" (pre-roll {runs['healthy'].options.get('settle', 0.0):.2f} s), --settle {args.settle:g} s dropped")
        print(f"  {'':10} {'FI':>12} {'FI on TSA':>12} {'existing':>12}")
        for label in ("healthy", "faulty"):
            r = ind[label]
            print(f"  {label:10} {r.fi:12.4g} {r.fi_tsa:12.4g} {r.fi_existing:12.4g}")
        ratio = f.fi / h.fi if h.fi else float("inf")
        ratio_t = f.fi_tsa / h.fi_tsa if h.fi_tsa else float("inf")
        ratio_e = f.fi_existing / h.fi_existing if h.fi_existing else float("inf")
        print(f"  {'ratio':10} {ratio:12.3g} {ratio_t:12.3g} {ratio_e:12.3g}")
        print("  (thesis, simulation condition I: FI 2.8e-3 healthy, 8.9e-3 faulty)")
        verdict = "DETECTED" if ratio > DEMO_ALARM_RATIO else "not detected"
        print(f"  verdict: {verdict}: the cracked run's FI is {ratio:.3g} x the healthy run's "
              f"(alarm above {DEMO_ALARM_RATIO:g} x the healthy baseline of the same gearbox).")
        print("  These runs are noise-free; `empt.detectability` says which crack a noisy sensor sees.")
    else:
        print("\n(fault indicators skipped: they need the generator's i_abc and encoder "
              "channels)")

    marks = {}
    for key, lab in (("stage2.mesh_frequency_hz", "f_GM"),):
        if key in op:
            marks[lab] = float(op[key])
    if f_n is not None:
        marks["f_N"] = float(f_n)
    written = []
    for channel, name in (("generator.i_q", "current_spectrum_iq.png"),
                          ("generator.i_abc", "current_spectrum_phase_a.png")):
        if channel not in runs["healthy"]:
            continue
        fig = plot_spectra_compare(
            runs, channel, fmin=0.0, fmax=1000.0, start=args.settle, band=(400.0, 500.0),
            marks=marks, title=f"{channel}{' (phase a)' if channel.endswith('abc') else ''}: "
                               f"healthy vs cracked annulus tooth, condition {args.condition}")
        fig.savefig(out / name, dpi=120)
        close(fig)
        written.append(name)
    for label, res in runs.items():
        fig = res.plot(start=args.settle, title=f"{label}, condition {args.condition}")
        fig.savefig(out / f"waveforms_{label}.png", dpi=120)
        close(fig)
        written.append(f"waveforms_{label}.png")
    print(f"\nwrote to {out}/: mode_shapes.png, " + ", ".join(written))
    return 0
