"""``empt fmu``: a scenario as an FMI 3.0 co-simulation FMU (:func:`empt.fmi.export_fmu`)."""

from __future__ import annotations

from ._common import SCENARIO_HELP, channels_arg, model_from_arg, parse_assignment

__all__ = ["register", "cmd_fmu"]


def register(subparsers) -> None:
    """Add ``fmu``."""
    p = subparsers.add_parser(
        "fmu", help="export a scenario as an FMI 3.0 co-simulation FMU",
        description="Write a scenario (file, preset, shipped name) as an FMI 3.0 co-simulation "
                    "FMU carrying empt's integrator: inputs among the drives' commands and loads, "
                    "outputs any channels, solver options as parameters (docs/fmi.md). The "
                    "first export builds the FMU runtime (cargo, about 2 minutes).")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("-o", "--output", default="model.fmu", help="FMU file (default model.fmu)")
    p.add_argument("--inputs", help="comma-separated inputs, e.g. motor.speed_command "
                                    "(--list shows them; default none)")
    p.add_argument("--outputs", help="comma-separated output channels (default: the core's "
                                     "default set)")
    p.add_argument("--fmi-version", default="3.0", choices=("3.0", "2.0"),
                   help="FMI version (default 3.0)")
    p.add_argument("--rtol", type=float, default=1e-6, help="default tolerance (default 1e-6)")
    p.add_argument("--method", default="dopri5", help="default integrator (default dopri5)")
    p.add_argument("--settle", default="auto",
                   help="pre-roll before t = 0, s, or 'auto' (default: as empt simulate)")
    p.add_argument("--step-size", type=float, default=1e-3,
                   help="default communication step of the model description, s (default 1e-3)")
    p.add_argument("--stop-time", type=float, help="default stop time, s")
    p.add_argument("--set", dest="assignments", action="append", type=parse_assignment,
                   default=[], metavar="PATH=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--list", action="store_true",
                   help="print the model's inputs and channels with their units, and exit")
    p.set_defaults(func=cmd_fmu)


def cmd_fmu(args) -> int:
    from ..fmi import channel_units, export_fmu, model_inputs
    model = model_from_arg(args.scenario, args.assignments)
    if args.list:
        print("inputs:")
        for i in model_inputs(model):
            print(f"  {i['name']:<34} {i['unit']:<6} start {i['start']:.6g}  {i['description']}")
        print("channels (* = default output):")
        for name, width, unit, default in channel_units(model):
            cols = f" x{width}" if width > 1 else ""
            print(f"  {'*' if default else ' '} {name:<34} {unit}{cols}")
        return 0
    settle = args.settle if args.settle == "auto" else float(args.settle)
    path = export_fmu(model, args.output, inputs=channels_arg(args.inputs),
                      outputs=channels_arg(args.outputs), rtol=args.rtol, method=args.method,
                      settle=settle, step_size=args.step_size, stop_time=args.stop_time,
                      fmi_version=args.fmi_version)
    print(f"wrote {path}")
    return 0
