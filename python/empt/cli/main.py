"""The ``empt`` command line: the parser and :func:`main`.

Each command group is a module of this package with a ``register(subparsers)`` function that
adds its parsers and sets ``func=`` (a function of the parsed ``args`` returning an exit code):
:mod:`~empt.cli.simulation` (``demo``, ``simulate``, ``modes``, ``info``),
:mod:`~empt.cli.detect`, :mod:`~empt.cli.rattle`, :mod:`~empt.cli.sweep`,
:mod:`~empt.cli.reproduce`, :mod:`~empt.cli.runup`, :mod:`~empt.cli.fmu`.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from typing import Optional, Sequence

from ..errors import CancelledError, EmptError
from ..plotting import use_agg
from . import detect, fmu, rattle, reproduce, runup, simulation, sweep
from ._common import err

__all__ = ["main", "build_parser", "GROUPS"]

#: The command groups, in the order of ``empt --help``.
GROUPS = (simulation, detect, rattle, sweep, reproduce, runup, fmu)


class _Parser(argparse.ArgumentParser):
    """argparse with a usage error on one line (``empt detect: error: ... (see --help)``), exit
    code 2 as argparse's; the subcommands' parsers are of this class too."""

    def error(self, message):  # noqa: D401 - argparse's hook
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser, with every command registered."""
    parser = _Parser(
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
    """Entry point of the ``empt`` command; returns the exit code.

    Every error is answered with one line on stderr (``empt: Class: message``) and exit code 2;
    an interrupt with 130. Output into a closed pipe (``empt info ... | head``) ends quietly.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    use_agg()
    shown, warnings.showwarning = warnings.showwarning, _show_warning
    try:
        return _run(args)
    finally:
        warnings.showwarning = shown


def _run(args) -> int:
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return rc
    except BrokenPipeError:
        return _broken_pipe()
    except (KeyboardInterrupt, CancelledError):
        err("interrupted")
        return 130
    except EmptError as exc:
        err(f"{type(exc).__name__}: {_one_line(exc)}")
        return 2
    except (ImportError, NotImplementedError, OSError, ValueError,
            argparse.ArgumentTypeError) as exc:
        # user input the typed errors do not cover: a bad path, a bad number (a TypeError or
        # any other exception is a bug of empt and keeps its traceback)
        err(f"{type(exc).__name__}: {_one_line(exc)}")
        return 2


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning of a command as one line, ``empt: StallWarning: ...`` (no source line)."""
    stream = file if file is not None else sys.stderr
    try:
        stream.write(f"empt: {category.__name__}: {' '.join(str(message).split())}\n")
    except (OSError, ValueError):  # pragma: no cover - stderr gone
        pass


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _broken_pipe() -> int:
    """The reader of stdout went away (``| head``): point stdout at devnull so that the final
    flush at exit does not print "Broken pipe", and end quietly (the Python docs' recipe)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - stdout without a descriptor
        pass
    return 141  # 128 + SIGPIPE, as a shell reports a command killed by a closed pipe
