"""The ``empt`` command line (``empt = "empt.cli:main"``, ``python -m empt``)."""

from __future__ import annotations

from ._common import model_from_arg, parse_assignment
from .main import build_parser, main

__all__ = ["main", "build_parser", "parse_assignment", "model_from_arg"]
