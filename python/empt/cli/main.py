"""The ``empt`` command line: the parser and :func:`main`.

Each command group is a module of this package with a ``register(subparsers)`` function that
adds its parsers and sets ``func=`` (a function of the parsed ``args`` returning an exit code):
:mod:`~empt.cli.simulation` (``demo``, ``simulate``, ``modes``, ``info``),
:mod:`~empt.cli.detect`, :mod:`~empt.cli.rattle`, :mod:`~empt.cli.sweep`,
:mod:`~empt.cli.reproduce`.
"""

from __future__ import annotations

import argparse
from typing import Optional, Sequence

from ..errors import CancelledError, EmptError
from ..plotting import use_agg
from . import detect, rattle, reproduce, simulation, sweep
from ._common import err

__all__ = ["main", "build_parser", "GROUPS"]

#: The command groups, in the order of ``empt --help``.
GROUPS = (simulation, detect, rattle, sweep, reproduce)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser, with every command registered."""
    parser = argparse.ArgumentParser(
        prog="empt",
        description="Electro-mechanical power-train dynamics and gearbox fault detection "
                    "from stator current.")
    try:
        from .._empt import __version__ as core_version
    except ImportError:  # pragma: no cover - unbuilt source tree
        core_version = "not built"
    parser.add_argument("--version", action="version", version=f"empt core {core_version}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    for group in GROUPS:
        group.register(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``empt`` command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    use_agg()
    try:
        return int(args.func(args) or 0)
    except (KeyboardInterrupt, CancelledError):
        err("interrupted")
        return 130
    except EmptError as exc:
        err(f"{type(exc).__name__}: {exc}")
        return 2
    except (ImportError, NotImplementedError, OSError) as exc:
        err(str(exc))
        return 1
