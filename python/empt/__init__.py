"""empt: dynamics of electro-mechanical power-trains and gearbox fault detection from current."""
from __future__ import annotations

from . import errors
from .errors import EmptError

__all__ = ["EmptError", "errors"]
