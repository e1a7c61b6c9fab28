"""``empt rattle``: the gear-rattle analysis of thesis Ch. 4 (Figs 4.7-4.9).

The command's parser and handler are still defined next to the analysis, in
:func:`empt.rattle.add_rattle_command`; this module registers them.
"""

from __future__ import annotations

from ..rattle import add_rattle_command

__all__ = ["register"]

register = add_rattle_command
