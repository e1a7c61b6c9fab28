"""``empt detect``: the resonance-residual indicator of a measured current record.

The command's parser and handler are still defined next to the pipeline, in
:func:`empt.detect.add_detect_command`; this module registers them.
"""

from __future__ import annotations

from ..detect import add_detect_command

__all__ = ["register"]

register = add_detect_command
