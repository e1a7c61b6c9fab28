"""What the command groups share: scenario arguments, ``--set`` values, run options."""

from __future__ import annotations

import argparse
import sys
from typing import List, Optional, Sequence

from .. import _toml
from ..model import METHODS
from ..scenario import resolve_model

__all__ = ["parse_assignment", "model_from_arg", "add_run_options", "add_scenario_arguments",
           "channels_arg", "close", "err"]

#: Help of a SCENARIO argument.
SCENARIO_HELP = ("scenario .toml/.json, a preset name (testbed, testbed:II) "
                 "or a shipped scenario (testbed-cracked, testbed-runup)")


def err(msg: str) -> None:
    """Print ``empt: msg`` on stderr."""
    print(f"empt: {msg}", file=sys.stderr)


def parse_assignment(text: str):
    """``KEY=VALUE`` with VALUE read as a TOML value (number, string, array, inline table);
    a bare word that is not TOML is taken as a string."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    key, value = key.strip(), value.strip()
    try:
        parsed = _toml.loads(f"v = {value}")["v"]
    except _toml.TOMLDecodeError:
        parsed = value
    return key, parsed


def model_from_arg(scenario: str, assignments: Sequence = ()):
    """A scenario path, a preset name (``testbed``, ``testbed:II``) or a scenario shipped in
    ``empt/data`` (``testbed-cracked``), plus ``--set`` overrides
    (:func:`empt.scenario.resolve_model`, which :func:`empt.simulate` uses too)."""
    model = resolve_model(scenario)
    if assignments:
        model = model.with_overrides(dict(assignments))
    return model


def channels_arg(text: Optional[str]) -> Optional[List[str]]:
    if text is None:
        return None
    return [c.strip() for c in text.split(",") if c.strip()]


def add_run_options(p: argparse.ArgumentParser, *, defaults_note: str) -> None:
    p.add_argument("--duration", type=float, help=f"simulated time, s ({defaults_note})")
    p.add_argument("--fs", type=float, help=f"output sample rate, Hz ({defaults_note})")
    p.add_argument("--dt", type=float, help="integration step, s (default: the core's choice)")
    p.add_argument("--method", choices=METHODS,
                   help="integrator (default: the core's)")
    p.add_argument("--rtol", type=float, help="relative tolerance of the adaptive method")
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress bar")




def add_scenario_arguments(p: argparse.ArgumentParser, *, set_help: str) -> None:
    """SCENARIO and ``--set PATH=VALUE`` (repeatable)."""
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--set", dest="assignments", action="append", type=parse_assignment,
                   default=[], metavar="PATH=VALUE", help=set_help)


def close(fig) -> None:
    """Close a pyplot figure."""
    import matplotlib.pyplot as plt

    plt.close(fig)
