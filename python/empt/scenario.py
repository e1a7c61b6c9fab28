"""Scenario files: a model and its run options in TOML.

Two forms. A preset with changes::

    [model]
    preset = "testbed"          # empt.testbed
    condition = "II"            # Table 5.4
    speed_profile = "runup"     # optional, a named profile of the preset
    [model.overrides]
    "coupling2.stiffness" = 6e4
    [model.overrides.stage2.ring_mesh.stiffness]
    k_min = 1.3e8
    [[model.faults]]
    stage = 2
    gear = "annulus"
    stiffness_drop = [3e7, 2e7]

    [simulation]
    duration = 4.0
    fs = 50000.0

or the full description the core reads (what :meth:`Model.save` writes)::

    name = "my-train"
    [[components]]
    type = "pmsm"
    name = "motor"
    ...

A full description may carry named override sets, ``[conditions.NAME]`` and
``[speed_profiles.NAME]`` (dotted paths as keys, as ``python/empt/data/testbed.toml`` does), and a
``[model]`` table selecting them (``condition``, ``speed_profile``) plus ``overrides`` and
``faults``. Errors are :class:`empt.errors.ScenarioError` naming the offending key.
"""

from __future__ import annotations

import math
import os
import re
from typing import Any, Mapping, Union

from .errors import ScenarioError, UnknownComponentError
from .model import SIMULATION_KEYS, Model, ToothFault, _suggest

try:  # Python >= 3.11
    import tomllib as _toml
except ImportError:  # pragma: no cover
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["load_scenario", "loads_scenario", "dumps_toml", "apply_variants"]

_TOP_KEYS = ("name", "components", "reference", "model", "simulation", "conditions",
             "speed_profiles")
_MODEL_KEYS = ("preset", "condition", "speed_profile", "overrides", "faults")


def load_scenario(path: Union[str, os.PathLike]) -> Model:
    """Read a scenario TOML (or a model JSON) into a :class:`~empt.Model`.

    Parameters
    ----------
    path : str or path-like
        ``.toml`` scenario (see the module docs) or ``.json`` model spec.

    Returns
    -------
    Model
        with ``model.simulation`` holding the file's ``[simulation]`` table.

    Raises
    ------
    ScenarioError
        Unreadable file, unknown key, unknown preset / condition / profile, bad fault.
    UnknownComponentError
        An override names a component the model does not have.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {path!r}: {exc.strerror}", field="") from exc
    if path.endswith(".json"):
        import json

        try:
            return Model(json.loads(raw.decode("utf-8")))
        except ValueError as exc:
            if isinstance(exc, ScenarioError):
                raise
            raise ScenarioError(f"{path}: not valid JSON: {exc}", field="") from exc
    return loads_scenario(raw.decode("utf-8"), source=path)


def loads_scenario(text: str, *, source: str = "<string>") -> Model:
    """Like :func:`load_scenario`, from TOML text."""
    try:
        doc = _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}", field="") from exc
    return scenario_from_dict(doc, source=source)


def scenario_from_dict(doc: Mapping[str, Any], *, source: str = "<dict>") -> Model:
    """Build the model of a parsed scenario document."""
    for key in doc:
        if key not in _TOP_KEYS:
            raise ScenarioError(
                f"{source}: unknown top-level key {key!r}{_suggest(key, _TOP_KEYS)}; "
                f"allowed: {', '.join(_TOP_KEYS)}", field=key)
    section = doc.get("model", {})
    if not isinstance(section, Mapping):
        raise ScenarioError(f"{source}: [model] must be a table", field="model")
    for key in section:
        if key not in _MODEL_KEYS:
            raise ScenarioError(
                f"{source}: unknown key model.{key}{_suggest(key, _MODEL_KEYS)}; "
                f"allowed: {', '.join(_MODEL_KEYS)}", field=f"model.{key}")
    simulation = doc.get("simulation", {})
    if not isinstance(simulation, Mapping):
        raise ScenarioError(f"{source}: [simulation] must be a table", field="simulation")
    for key in simulation:
        if key not in SIMULATION_KEYS:
            raise ScenarioError(
                f"{source}: unknown key simulation.{key}{_suggest(key, SIMULATION_KEYS)}; "
                f"allowed: {', '.join(SIMULATION_KEYS)}", field=f"simulation.{key}")

    preset = section.get("preset")
    if preset is not None:
        if "components" in doc:
            raise ScenarioError(
                f"{source}: give either [model] preset or [[components]], not both",
                field="model.preset")
        from .presets import PRESETS

        if preset not in PRESETS:
            raise ScenarioError(
                f"{source}: unknown preset {preset!r}{_suggest(str(preset), PRESETS)}; "
                f"presets: {', '.join(PRESETS)}", field="model.preset")
        kwargs = {k: section[k] for k in ("condition", "speed_profile") if k in section}
        model = PRESETS[preset](**kwargs)
        sim = dict(model.simulation)
    else:
        if "components" not in doc:
            raise ScenarioError(
                f"{source}: a scenario needs [model] preset = ... or a [[components]] list",
                field="components")
        spec = {k: doc[k] for k in ("name", "components", "reference") if k in doc}
        model = Model(spec)
        model = apply_variants(
            model, doc, condition=section.get("condition"),
            speed_profile=section.get("speed_profile"), source=source)
        sim = {}

    overrides = section.get("overrides", {})
    if not isinstance(overrides, Mapping):
        raise ScenarioError(f"{source}: model.overrides must be a table", field="model.overrides")
    if overrides:
        model = model.with_overrides(_flatten_overrides(overrides, model))
    faults = section.get("faults", [])
    if not isinstance(faults, list):
        raise ScenarioError(f"{source}: model.faults must be an array of tables ([[model.faults]])",
                            field="model.faults")
    model = model.with_faults(
        [ToothFault.from_dict(f, field=f"model.faults[{i}]") for i, f in enumerate(faults)])
    sim.update(simulation)
    model.simulation = dict(sim)
    return model


def apply_variants(model: Model, doc: Mapping[str, Any], *, condition=None, speed_profile=None,
                   source: str = "<dict>") -> Model:
    """Apply a document's named ``[conditions.X]`` / ``[speed_profiles.Y]`` override sets."""
    for table, choice in (("conditions", condition), ("speed_profiles", speed_profile)):
        if choice is None:
            continue
        sets = doc.get(table, {})
        key = str(choice)
        if key not in sets:
            raise ScenarioError(
                f"{source}: unknown {table[:-1].replace('_', ' ')} {key!r}"
                f"{_suggest(key, sets)}; available: {', '.join(sets) or 'none'}",
                field=f"model.{'condition' if table == 'conditions' else 'speed_profile'}",
                known=list(sets))
        model = model.with_overrides(_flatten_overrides(sets[key], model))
    return model


def _flatten_overrides(tree: Mapping[str, Any], model: Model) -> dict:
    """TOML nests dotted bare keys (``stage2.ring_mesh.k = 1`` becomes tables): turn the tree
    back into path -> value, keeping a component-level table as one merge."""
    flat: dict = {}
    for key, value in tree.items():
        if key in ("name", "simulation"):
            flat[key] = value
            continue
        head = key.split(".")[0].split("__")[0]
        if head not in model:
            raise UnknownComponentError(
                f"override {key!r}: no component named {head!r}{_suggest(head, model.components)}",
                field=key, name=head, known=model.components)
        flat[key] = value
    return flat


# --- TOML writing (tomllib reads only)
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


def dumps_toml(doc: Mapping[str, Any]) -> str:
    """Write a document of dicts, lists, strings and numbers as TOML (``None`` values omitted)."""
    lines: list = []
    _write_table(lines, "", doc, None)
    return "\n".join(lines).lstrip("\n") + "\n"
