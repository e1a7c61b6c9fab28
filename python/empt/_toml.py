"""TOML for scenario and sweep files: ``loads`` (tomllib, or tomli before Python 3.11) and
:func:`dumps` (a small writer; tomllib reads only)."""

from __future__ import annotations

import math
import re
from typing import Any, Mapping

try:  # Python >= 3.11
    from tomllib import TOMLDecodeError, loads
except ImportError:  # pragma: no cover
    from tomli import TOMLDecodeError, loads  # type: ignore[no-redef]

__all__ = ["loads", "dumps", "TOMLDecodeError"]

_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _key(k: str) -> str:
    return k if _BARE.fullmatch(k) else _string(k)


_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r"}


def _string(s: str) -> str:
    out = "".join(_ESCAPES.get(ch) or (f"\\u{ord(ch):04x}" if ord(ch) < 0x20 or ord(ch) == 0x7F
                                       else ch) for ch in s)
    return f'"{out}"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, Mapping):
        inner = ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None)
        return "{ " + inner + " }" if inner else "{}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if hasattr(v, "tolist"):  # numpy scalars and arrays
        return _value(v.tolist())
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def _write_table(lines: list, prefix: str, table: Mapping[str, Any], header: str | None) -> None:
    if header is not None:
        lines.append("")
        lines.append(header)
    subtables = []
    for k, v in table.items():
        if v is None:  # TOML has no null: an absent key is the core's default
            continue
        if isinstance(v, Mapping) or _is_table_array(v):
            subtables.append((k, v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in subtables:
        path = f"{prefix}.{_key(k)}" if prefix else _key(k)
        if isinstance(v, Mapping):
            only_tables = bool(v) and all(
                isinstance(x, Mapping) or _is_table_array(x) for x in v.values() if x is not None)
            # a table holding only tables needs no header of its own
            _write_table(lines, path, v, None if only_tables else f"[{path}]")
        else:
            for item in v:
                _write_table(lines, path, item, f"[[{path}]]")


def dumps(doc: Mapping[str, Any]) -> str:
    """Write a document of dicts, lists, strings and numbers as TOML (``None`` values omitted)."""
    lines: list = []
    _write_table(lines, "", doc, None)
    return "\n".join(lines).lstrip("\n") + "\n"
