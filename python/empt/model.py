"""The model description: a power-train as a list of named components.

A :class:`Model` wraps the serialisable description that the Rust core reads (the schema of
``crates/empt_core/src/spec.rs``): a dict ``{"name": ..., "components": [...]}`` that goes to the
core as JSON. Python only edits and stores it; the core validates it, assembles it and derives
every number from it (operating point, mesh and fault frequencies, modes).

Reading scenario files is :mod:`empt.scenario`'s, running a model :mod:`empt.run`'s
(``empt.load_scenario(path)``, ``empt.simulate(model, ...)``, ``empt.modes(model)``).

Overrides address parameters by component name and path::

    model.with_overrides(coupling2={"stiffness": 6e4})
    model.with_overrides(**{"coupling2.stiffness": 6e4, "stage2.ring_mesh.stiffness.k_min": 1.3e8})
    model.with_overrides(coupling2__stiffness=6e4)
"""

from __future__ import annotations

import contextlib
import copy
import difflib
import json
import math
import os
import re
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Optional, Sequence, Tuple, Union

from . import _toml
from ._core import core as _core
from .errors import (EmptError, FaultDepthWarning, InvalidParameterError, ModelWarning,
                     ScenarioError, UnknownComponentError)

__all__ = ["Model", "ToothFault", "SIMULATION_KEYS"]

#: Keys of a model's default run options (``Model.simulation``, a scenario's ``[simulation]``).
SIMULATION_KEYS = ("duration", "fs", "dt", "method", "channels", "rtol")

# Field names of the core's schema (spec.rs), used only to reject a misspelt override early and
# to name it; the core remains the judge (``Model.summary()`` validates). A struct or kind not
# listed here (a component type added later) accepts any key and is checked by the core.
_PROFILE = {
    "constant": {"rpm"},
    "ramp": {"from_rpm", "to_rpm", "start", "duration"},
    "table": {"t", "rpm"},
}
_STIFFNESS = {
    "constant": {"k"},
    "rectangular": {"k_min", "k_max", "contact_ratio"},
    "table": {"phase", "k"},
}
_DRIVE = {
    "vector_control": {"speed", "speed_kp", "speed_ki", "current_kp", "current_ki", "v_max"},
    "torque_source": {"torque"},
    "resistive_load": {"resistance", "torque", "power"},
}
_MESH = {"stiffness", "damping_ratio", "damping", "half_backlash", "damping_in_gap",
         "transmission_error"}
_SHAFT = {"shear_modulus", "outer_diameter", "inner_diameter", "length"}
_COMPONENT = {
    "inertia": {"inertia"},
    "pmsm": {"pole_pairs", "rs", "ld", "lq", "flux_linkage", "inertia", "drive",
             "leakage_inductance", "encoder_ppr"},
    "coupling": {"between", "stiffness", "shaft", "damping", "damping_ratio", "inertia"},
    "rigid": {"between"},
    "planetary": {"planets", "teeth_sun", "teeth_planet", "teeth_ring", "base_radius_sun",
                  "base_radius_planet", "base_radius_carrier", "inertia_sun", "inertia_planet",
                  "inertia_carrier", "planet_mass", "sun_mesh", "ring_mesh", "planet_angles",
                  "sun_ring_phase", "faults"},
    "spur": {"teeth_pinion", "teeth_wheel", "base_radius_pinion", "base_radius_wheel",
             "inertia_pinion", "inertia_wheel", "mesh", "phase", "faults"},
    "speed_source": {"speed", "fluctuation", "fluctuation_order"},
    "torque_source": {"port", "mean", "harmonics"},
    "drag": {"port", "model"},
    "engine": {"inertia", "speed", "gain", "gain_deviation", "delay", "time_constant",
               "governor_kp", "governor_ki", "friction", "pulsation"},
}
# Which schema a nested dict follows: (parent schema tag, key) -> child schema tag.
_CHILD = {
    ("pmsm", "drive"): "drive",
    ("speed_source", "speed"): "profile",
    ("engine", "speed"): "profile",
    ("vector_control", "speed"): "profile",
    ("coupling", "shaft"): "shaft",
    ("planetary", "sun_mesh"): "mesh",
    ("planetary", "ring_mesh"): "mesh",
    ("spur", "mesh"): "mesh",
    ("mesh", "stiffness"): "stiffness",
}
_TAGGED = {"drive": _DRIVE, "profile": _PROFILE, "stiffness": _STIFFNESS}


def _exclusive() -> dict:
    """Alternatives of which the core wants exactly one (setting one removes the others), by
    ``kind``/``type``: the core's table (``EXCLUSIVE`` in crates/empt_core/src/sweep/path.rs,
    which the sweep paths apply too), read once."""
    global _EXCLUSIVE_CACHE
    if _EXCLUSIVE_CACHE is None:
        _EXCLUSIVE_CACHE = {tag: tuple(set(g) for g in groups)
                            for tag, groups in _core("exclusive_fields")().items()}
    return _EXCLUSIVE_CACHE


_EXCLUSIVE_CACHE: Optional[dict] = None


def _suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=3)
    return f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""


class _Node:
    """Where a path has got to: the container, its schema tag (None = unknown) and its path."""

    __slots__ = ("obj", "tag", "path")

    def __init__(self, obj, tag, path):
        self.obj, self.tag, self.path = obj, tag, path

    def allowed(self):
        """Allowed keys of this dict, or None if not known."""
        if self.tag is None or not isinstance(self.obj, dict):
            return None
        if self.tag in _COMPONENT:
            return _COMPONENT[self.tag] | {"name", "type"}
        if self.tag == "mesh":
            return _MESH
        if self.tag == "shaft":
            return _SHAFT
        kinds = _TAGGED.get(self.tag)
        if kinds is not None:
            fields = kinds.get(self.obj.get("kind"))
            return None if fields is None else fields | {"kind"}
        return None

    def kind_tag(self):
        """The tag used to look up children and exclusivity (the kind for tagged unions)."""
        if self.tag in _TAGGED and isinstance(self.obj, dict):
            return self.obj.get("kind")
        return self.tag

    def child(self, key):
        return _CHILD.get((self.kind_tag(), key)) or _CHILD.get((self.tag, key))


class Model:
    """A power-train description (the core's model spec) with editing and I/O helpers.

    Parameters
    ----------
    spec : dict
        ``{"name": str, "components": [ {"type": ..., "name": ..., ...}, ... ]}``, optionally
        ``"reference"``. Copied.
    simulation : dict, optional
        Default run options (``duration``, ``fs``, ``dt``, ``method``, ``channels``, ``rtol``),
        used by :func:`empt.simulate` and the CLI when an option is not given.

    Notes
    -----
    ``model["coupling2"]`` returns the component's dict itself (edits change the model);
    :meth:`with_overrides` returns an edited copy.
    """

    __hash__ = None  # mutable

    def __init__(self, spec: Mapping[str, Any], *, simulation: Mapping[str, Any] | None = None):
        if isinstance(spec, Model):
            simulation = spec.simulation if simulation is None else simulation
            spec = spec.spec
        if not isinstance(spec, Mapping):
            raise ScenarioError(f"a model spec must be a dict, not {type(spec).__name__}", field="")
        spec = copy.deepcopy(dict(spec))
        comps = spec.get("components")
        if not isinstance(comps, list) or not comps:
            raise ScenarioError("a model needs a non-empty 'components' list", field="components")
        seen = set()
        for i, comp in enumerate(comps):
            if not isinstance(comp, dict):
                raise ScenarioError(f"components[{i}] is not a table", field=f"components[{i}]")
            for key in ("type", "name"):
                if not isinstance(comp.get(key), str):
                    raise ScenarioError(f"components[{i}] needs a string '{key}'",
                                        field=f"components[{i}].{key}")
            if comp["name"] in seen:
                raise ScenarioError(f"two components are named {comp['name']!r}",
                                    field=f"components[{i}].name")
            seen.add(comp["name"])
        spec.setdefault("name", "")
        self.spec: dict = spec
        self.simulation: dict = _check_simulation(simulation or {})

    # --- construction
    @classmethod
    def from_json(cls, text: str, *, simulation: Mapping[str, Any] | None = None) -> "Model":
        """Model from the core's JSON description."""
        return cls(json.loads(text), simulation=simulation)

    # --- access
    @property
    def name(self) -> str:
        return self.spec.get("name", "")

    @property
    def components(self) -> list:
        """Component names, in order."""
        return [c["name"] for c in self.spec["components"]]

    def component(self, name: str) -> dict:
        """The component dict named ``name`` (live)."""
        for comp in self.spec["components"]:
            if comp["name"] == name:
                return comp
        raise UnknownComponentError(
            f"no component named {name!r}{_suggest(name, self.components)}; "
            f"components are {self.components}",
            field=name, name=name, known=self.components,
        )

    __getitem__ = component

    def __contains__(self, name: object) -> bool:
        return any(c["name"] == name for c in self.spec["components"])

    def __iter__(self):
        return iter(self.components)

    def __len__(self) -> int:
        return len(self.spec["components"])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Model):
            return NotImplemented
        return self.spec == other.spec and self.simulation == other.simulation

    def __repr__(self) -> str:
        parts = ", ".join(f"{c['name']}:{c['type']}" for c in self.spec["components"])
        return f"Model({self.name!r}, [{parts}])"

    def copy(self) -> "Model":
        return Model(self.spec, simulation=self.simulation)

    # --- editing
    def with_overrides(self, overrides: Mapping[str, Any] | None = None, /, **kw: Any) -> "Model":
        """A copy with parameters changed.

        Parameters
        ----------
        overrides, **kw
            ``component={"field": value, ...}`` (merged into the component), a dotted path
            ``"component.field.subfield": value`` or ``component__field__subfield=value``.
            A dict value merges into an existing dict unless its ``kind`` differs (then it
            replaces it). Setting one of the core's alternatives (``resistance`` / ``torque`` /
            ``power`` of a resistive load, ``stiffness`` / ``shaft`` of a coupling) removes the
            others. ``name=`` renames the model; ``simulation={...}`` updates the run options.

        Raises
        ------
        UnknownComponentError
            The first segment names no component.
        ScenarioError
            A later segment names no field of the schema, or a list index is out of range.
        """
        new = self.copy()
        items = dict(overrides or {})
        items.update(kw)
        for key, value in items.items():
            path = key.replace("__", ".")
            if path == "simulation":
                if not isinstance(value, Mapping):
                    raise ScenarioError("simulation overrides must be a dict", field="simulation")
                new.simulation = _check_simulation({**new.simulation, **value})
            elif path in ("name", "reference"):
                if value is None:
                    new.spec.pop(path, None)
                else:
                    new.spec[path] = copy.deepcopy(value)
            else:
                new._set_path(path, value)
        return new

    def with_faults(self, *faults: Union["ToothFault", Iterable["ToothFault"]]) -> "Model":
        """A copy with tooth faults appended to their stages' ``faults`` lists."""
        new = self.copy()
        for f in _flatten_faults(faults):
            f.apply(new)
        return new

    def _set_path(self, path: str, value: Any) -> None:
        segments = path.split(".")
        comp = self.component(segments[0])
        node = _Node(comp, comp["type"] if comp["type"] in _COMPONENT else None, segments[0])
        if len(segments) == 1:
            if not isinstance(value, Mapping):
                raise ScenarioError(
                    f"override of component {segments[0]!r} must be a dict of its fields, "
                    f"not {type(value).__name__}", field=path)
            _merge(node, value)
            return
        for seg in segments[1:-1]:
            node = _descend(node, seg, create=True)
        _assign(node, segments[-1], value)

    # --- I/O
    def to_dict(self) -> dict:
        """A deep copy of the spec."""
        return copy.deepcopy(self.spec)

    def to_json(self, indent: int | None = None) -> str:
        """The JSON that the core reads.

        Raises :class:`~empt.errors.InvalidParameterError` naming the field (as
        ``coupling2.stiffness``) for a NaN or infinite number, which JSON cannot carry.
        """
        try:
            return json.dumps(self.spec, indent=indent, allow_nan=False)
        except ValueError:
            # (the walk that names the field only when there is a bad number: it costs ten
            # times the serialisation, which every simulate call makes)
            _check_finite(self.spec, "")
            raise

    def built(self):
        """The model as the core assembled it (``empt._empt.BuiltModel``).

        :func:`empt.simulate`, :func:`empt.modes`, :func:`empt.frf`, :meth:`summary` and
        :class:`empt.Session` pass it to the core instead of the JSON text, so that a model is
        parsed and assembled once, not once per call. It is kept while :meth:`to_json` is
        unchanged: an edit to the description (``model["coupling2"]["stiffness"] = ...``)
        builds it again on the next call.

        Raises
        ------
        empt.errors.ModelError
            (a subclass of it) if the core rejects the description.
        """
        text = self.to_json()
        cached = self.__dict__.get("_built")
        if cached is None or cached[0] != text:
            with component_names(self.spec):
                cached = (text, _core("BuiltModel")(text))
            self._built = cached
        return cached[1]

    def __getstate__(self) -> dict:
        # the built model is the core's object: copies and pickles rebuild it when needed
        return {k: v for k, v in self.__dict__.items() if k != "_built"}

    def to_toml(self) -> str:
        """A scenario file holding the full component list and the run options."""
        doc = {k: v for k, v in self.spec.items() if k != "components"}
        doc["components"] = self.spec["components"]
        if self.simulation:
            doc["simulation"] = self.simulation
        return _toml.dumps(doc)

    def save(self, path: Union[str, os.PathLike]) -> None:
        """Write the model as a scenario TOML (``.json`` suffix: the core's JSON)."""
        text = self.to_json(indent=2) if str(path).endswith(".json") else self.to_toml()
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)

    # --- core queries
    def summary(self) -> "ModelSummary":
        """Validate with the core and return what it derived.

        Returns
        -------
        ModelSummary
            dict with ``dofs``, ``ports``, ``channels``, ``components`` and ``operating_point``
            (speeds, load resistance and currents, mesh and fault frequencies, as the core
            computes them); ``str()`` of it is a readable report.

        Raises
        ------
        empt.errors.ModelError
            (a subclass of it) if the core rejects the description.
        """
        built = self.built()
        with component_names(self.spec):
            return ModelSummary(_core("validate")(built), name=self.name)

    def validate(self) -> "ModelSummary":
        """Alias of :meth:`summary`."""
        return self.summary()

    def lint(self) -> list:
        """What in the description is legal but probably not meant, as ``(category, message)``
        pairs (``category`` an :class:`~empt.errors.EmptWarning` subclass); :func:`empt.simulate`
        issues them as warnings and lists them in ``SimulationResult.warnings``.

        - a tooth fault's ``stiffness_drop`` above the mesh stiffness it is taken from (the core
          clamps the stiffness at zero: :class:`~empt.errors.FaultDepthWarning`);
        - a ``reference`` speed next to a motor's own speed command or a speed source, which
          defines the nominal rotation instead (:class:`~empt.errors.ModelWarning`).
        """
        out = [(FaultDepthWarning, m) for m in _fault_depth_notes(self.spec)]
        note = reference_conflict(self.spec)
        if note:
            out.append((ModelWarning, note))
        return out

    @property
    def operating_point(self) -> dict:
        """The core's steady operating point (``summary()["operating_point"]``)."""
        return dict(self.summary().get("operating_point", {}))


class ModelSummary(dict):
    """What the core derived from a model (a dict; ``str()`` formats it)."""

    def __init__(self, data: Mapping[str, Any], *, name: str = ""):
        super().__init__(data)
        self.model_name = name

    def __str__(self) -> str:
        lines = [f"model {self.model_name!r}" if self.model_name else "model"]
        comps = self.get("components") or []
        if comps:
            lines.append("components: " + ", ".join(
                f"{c.get('name')} ({c.get('type')})" for c in comps))
        dofs = self.get("dofs") or []
        lines.append(f"{len(dofs)} DOFs: " + ", ".join(map(str, dofs)))
        op = self.get("operating_point") or {}
        if op:
            lines.append("operating point:")
            width = max(len(k) for k in op)
            for k, v in op.items():
                lines.append(f"  {k:<{width}}  {_fmt(v)}")
        chans = self.get("channels") or []
        if chans:
            lines.append(f"{len(chans)} channels: " + ", ".join(chans))
        return "\n".join(lines)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


#: The integration methods a run can name (``simulation.method``, ``simulate(method=)``, the
#: command line's ``--method``, a sweep's runs, an FMU's ``method`` parameter).
METHODS = ("galpha", "dopri5", "tsit5", "exponential")
_METHODS = METHODS


def _check_simulation(sim: Mapping[str, Any]) -> dict:
    sim = dict(sim)
    for key in sim:
        if key not in SIMULATION_KEYS:
            raise ScenarioError(
                f"unknown simulation option {key!r}{_suggest(key, SIMULATION_KEYS)}; "
                f"allowed: {', '.join(SIMULATION_KEYS)}",
                field=f"simulation.{key}", known=list(SIMULATION_KEYS))
    sim = {k: v for k, v in sim.items() if v is not None}
    for key in ("duration", "fs", "dt", "rtol"):
        if key in sim and not is_positive_number(sim[key]):
            raise ScenarioError(
                f"simulation.{key} = {sim[key]!r}: allowed a finite number > 0",
                field=f"simulation.{key}", value=repr(sim[key]), allowed="finite, > 0")
    if "method" in sim and sim["method"] not in _METHODS:
        raise ScenarioError(
            f"simulation.method = {sim['method']!r}: allowed {', '.join(_METHODS)}",
            field="simulation.method", value=repr(sim["method"]), allowed=list(_METHODS))
    ch = sim.get("channels")
    if ch is not None and not isinstance(ch, str) and not (
            isinstance(ch, (list, tuple)) and all(isinstance(c, str) for c in ch)):
        raise ScenarioError(
            f"simulation.channels = {ch!r}: allowed a list of channel names",
            field="simulation.channels", value=repr(ch), allowed="list of str")
    return sim


def is_positive_number(x: Any) -> bool:
    """A real number (not a bool or a string), finite and > 0."""
    return (isinstance(x, (int, float)) or _is_np_real(x)) and not isinstance(x, bool) \
        and math.isfinite(float(x)) and float(x) > 0


def _is_np_real(x: Any) -> bool:
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        return False
    return isinstance(x, (np.integer, np.floating))


# --- the user's names in errors: `coupling2.stiffness`, not `components[5].stiffness`
_COMPONENT_INDEX = re.compile(r"components\[(\d+)\]")
_JSON_POSITION = re.compile(r":? ?(at )?line \d+ column \d+")


def _user_path(spec: Mapping[str, Any], path: str) -> str:
    comps = spec.get("components") or []

    def name(m):
        i = int(m.group(1))
        if i < len(comps) and isinstance(comps[i], dict) and isinstance(comps[i].get("name"), str):
            return comps[i]["name"]
        return m.group(0)

    return _COMPONENT_INDEX.sub(name, path)


def _check_finite(obj: Any, path: str, spec: Mapping[str, Any] | None = None) -> None:
    """Refuse NaN / infinity anywhere in a description, naming the path as the user wrote it."""
    spec = obj if spec is None else spec
    if isinstance(obj, float):
        if not math.isfinite(obj):
            where = _user_path(spec, path) or "value"
            raise InvalidParameterError(
                f"invalid parameter `{where}` = {obj}: allowed a finite number",
                field=where, value=obj, allowed="finite")
    elif isinstance(obj, Mapping):
        for k, v in obj.items():
            _check_finite(v, f"{path}.{k}" if path else str(k), spec)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_finite(v, f"{path}[{i}]", spec)


@contextlib.contextmanager
def component_names(spec: Mapping[str, Any]):
    """Re-word a core error about ``components[i]`` with the component's name, and drop the
    position in the JSON text the user never wrote."""
    try:
        yield
    except EmptError as exc:
        fld = getattr(exc, "field", None)
        msg = str(exc)
        new_msg = _user_path(spec, msg)
        if isinstance(fld, str) and _COMPONENT_INDEX.search(fld):
            new_fld = _user_path(spec, fld)
            exc.field = new_fld
            exc.fields["field"] = new_fld
            exc.fields.setdefault("core_field", fld)
        if "expected value" in new_msg or "invalid type" in new_msg:
            new_msg = _JSON_POSITION.sub("", new_msg)
        if new_msg != msg:
            exc.args = (new_msg,) + tuple(exc.args[1:])
        raise


# --- lint: legal but probably not meant
def reference_conflict(spec: Mapping[str, Any]) -> str:
    """A note when the description's ``reference`` speed is ignored because a motor's speed
    command (or a speed source) defines the nominal rotation; else ``""``."""
    ref = spec.get("reference")
    if not ref:
        return ""
    for comp in spec.get("components") or []:
        if not isinstance(comp, dict):
            continue
        drive = comp.get("drive") if comp.get("type") == "pmsm" else None
        if isinstance(drive, dict) and drive.get("kind") == "vector_control" and "speed" in drive:
            own = f"{comp.get('name')}.drive.speed"
        elif comp.get("type") == "speed_source":
            own = f"{comp.get('name')}.speed"
        else:
            continue
        port = ref.get("port") if isinstance(ref, dict) else None
        return (f"reference (port {port!r}) is not used: {own} defines the nominal speed; "
                f"remove one of reference.speed and {own}")
    return ""


def _mesh_floor(stiffness: Any):
    """(single-contact, double-contact) stiffness of a mesh's stiffness table, or None."""
    if not isinstance(stiffness, dict):
        return None
    kind = stiffness.get("kind")
    try:
        if kind == "constant":
            k = float(stiffness["k"])
            return k, k
        if kind == "rectangular":
            return float(stiffness["k_min"]), float(stiffness["k_max"])
        if kind in ("table", "smooth"):
            k = min(float(v) for v in stiffness["k"])
            return k, k
    except (KeyError, TypeError, ValueError):
        return None
    return None


_FAULT_MESHES = {"annulus": ("ring_mesh",), "ring": ("ring_mesh",), "sun": ("sun_mesh",),
                 "planet": ("sun_mesh", "ring_mesh"), "pinion": ("mesh",), "wheel": ("mesh",)}


def _fault_depth_notes(spec: Mapping[str, Any]) -> list:
    notes = []
    for comp in spec.get("components") or []:
        if not isinstance(comp, dict) or not isinstance(comp.get("faults"), list):
            continue
        for i, f in enumerate(comp["faults"]):
            if not isinstance(f, dict):
                continue
            drop = f.get("stiffness_drop")
            if isinstance(drop, (list, tuple)) and len(drop) == 2:
                single, double = drop
            else:
                single = double = drop
            try:
                single, double = float(single), float(double)
            except (TypeError, ValueError):
                continue
            for mesh in _FAULT_MESHES.get(str(f.get("gear")), ()):
                floor = _mesh_floor((comp.get(mesh) or {}).get("stiffness")
                                    if isinstance(comp.get(mesh), dict) else None)
                if floor is None:
                    continue
                if single > floor[0] or double > floor[1]:
                    notes.append(
                        f"{comp.get('name')}.faults[{i}].stiffness_drop = {drop!r} exceeds the "
                        f"{mesh} stiffness ({floor[0]:.4g} N/m single contact, {floor[1]:.4g} "
                        f"N/m double contact): the core clamps the faulty mesh's stiffness at 0")
                    break
    return notes


def _descend(node: _Node, seg: str, *, create: bool) -> _Node:
    path = f"{node.path}.{seg}"
    obj = node.obj
    if isinstance(obj, list):
        try:
            index = int(seg)
            return _Node(obj[index], None, path)
        except (ValueError, IndexError):
            raise ScenarioError(f"{path}: no element {seg!r} in a list of {len(obj)}",
                                field=path) from None
    if not isinstance(obj, dict):
        raise ScenarioError(f"{path}: {node.path} is a {type(obj).__name__}, not a table",
                            field=path)
    allowed = node.allowed()
    if seg not in obj:
        if allowed is not None and seg not in allowed:
            raise ScenarioError(
                f"{path}: {node.path} has no field {seg!r}{_suggest(seg, allowed)}",
                field=path, name=seg, known=sorted(allowed))
        if not create or allowed is None:
            raise ScenarioError(f"{path}: {node.path} has no field {seg!r}", field=path, name=seg)
        obj[seg] = {}
    return _Node(obj[seg], node.child(seg), path)


def _assign(node: _Node, key: str, value: Any) -> None:
    path = f"{node.path}.{key}"
    obj = node.obj
    if isinstance(obj, list):
        try:
            index = int(key)
            obj[index] = copy.deepcopy(value)
        except (ValueError, IndexError):
            raise ScenarioError(f"{path}: no element {key!r} in a list of {len(obj)}",
                                field=path) from None
        return
    if not isinstance(obj, dict):
        raise ScenarioError(f"{path}: {node.path} is not a table", field=path)
    allowed = node.allowed()
    if key in ("name", "type") and node.tag in _COMPONENT:
        raise ScenarioError(f"{path}: a component's {key} cannot be overridden", field=path)
    if allowed is not None and key not in allowed and key not in obj:
        raise ScenarioError(
            f"{path}: {node.path} has no field {key!r}{_suggest(key, allowed)}",
            field=path, name=key, known=sorted(allowed))
    if isinstance(value, Mapping) and isinstance(obj.get(key), dict) and (
            value.get("kind", obj[key].get("kind")) == obj[key].get("kind")):
        _merge(_Node(obj[key], node.child(key), path), value)
        return
    _clear_alternatives(node, key)
    if value is None:
        obj.pop(key, None)
    else:
        obj[key] = copy.deepcopy(dict(value) if isinstance(value, Mapping) else value)


def _merge(node: _Node, values: Mapping[str, Any]) -> None:
    for key, value in values.items():
        _assign(node, key, value)


def _clear_alternatives(node: _Node, key: str) -> None:
    for group in _exclusive().get(node.kind_tag(), ()):
        if key in group:
            for other in group - {key}:
                node.obj.pop(other, None)


# --- tooth faults
StiffnessDrop = Union[float, Tuple[float, float]]


@dataclass
class ToothFault:
    """A damaged tooth: the mesh stiffness drops while it is in contact (thesis 3.5, 5.2.2.2).

    Parameters
    ----------
    stage : int or str
        The gear stage: ``2`` means the component ``"stage2"``; or a component name.
    gear : str
        ``"annulus"`` (or ``"ring"``), ``"sun"``, ``"planet"``; ``"pinion"``/``"wheel"`` on a
        spur pair.
    stiffness_drop : float or (float, float)
        N/m; one value, or (single-contact, double-contact) drops. The thesis FE result for a
        third of the tooth removed is ``(3e7, 2e7)``; §5.2.4.1 uses ``2e7``.
    tooth : int
        Index of the damaged tooth on its gear (0-based).
    planet : int
        Planet number (1-based) for a planet tooth.
    damage : empt.gears.RootCrack, FaceWidthLoss or Spall, optional
        The damage by its geometry, in place of ``stiffness_drop``, on a mesh whose stiffness
        is ``{kind = "geometry", ...}`` (docs/gears.md); sweep its fields by the path
        ``stageN.faults[i].damage.depth``.
    """

    stage: Union[int, str] = 2
    gear: str = "annulus"
    stiffness_drop: StiffnessDrop = 2e7
    tooth: int = 0
    planet: int = 1
    damage: Any = None

    @property
    def component(self) -> str:
        """Name of the stage component the fault belongs to."""
        return f"stage{self.stage}" if isinstance(self.stage, int) else str(self.stage)

    def to_spec(self) -> dict:
        """The entry of the stage's ``faults`` list in the core's schema."""
        if self.damage is not None:
            dmg = self.damage.to_spec() if hasattr(self.damage, "to_spec") else dict(self.damage)
            return {"gear": str(self.gear), "tooth": int(self.tooth), "planet": int(self.planet),
                    "damage": dmg}
        drop = self.stiffness_drop
        if isinstance(drop, (int, float)) and not isinstance(drop, bool):
            drop_spec: Any = float(drop)
        elif (isinstance(drop, Sequence) and not isinstance(drop, str) and len(drop) == 2
              and all(isinstance(d, (int, float)) and not isinstance(d, bool) for d in drop)):
            drop_spec = [float(drop[0]), float(drop[1])]
        else:
            raise ScenarioError(
                f"stiffness_drop must be a number or a (single, double) pair, not {drop!r}",
                field="stiffness_drop", value=repr(drop))
        for key in ("tooth", "planet"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) and not (
                    isinstance(v, float) and v.is_integer()):
                raise ScenarioError(f"fault {key} must be an integer, not {v!r}", field=key,
                                    value=repr(v))
        if not isinstance(self.gear, str):
            raise ScenarioError(f"fault gear must be a name (annulus, sun, planet ...), not "
                                f"{self.gear!r}", field="gear", value=repr(self.gear))
        return {"gear": str(self.gear), "tooth": int(self.tooth), "planet": int(self.planet),
                "stiffness_drop": drop_spec}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, field: str = "fault") -> "ToothFault":
        """From a scenario's ``[[model.faults]]`` table (keys as the constructor's)."""
        known = ("stage", "gear", "stiffness_drop", "tooth", "planet", "damage")
        for key in d:
            if key not in known:
                raise ScenarioError(
                    f"{field}: unknown fault key {key!r}{_suggest(key, known)}; "
                    f"allowed: {', '.join(known)}", field=f"{field}.{key}")
        d = dict(d)
        if isinstance(d.get("stiffness_drop"), list):
            d["stiffness_drop"] = tuple(d["stiffness_drop"])
        return cls(**d)

    def apply(self, model: Model) -> None:
        """Append this fault to ``model`` in place."""
        comp = model.component(self.component)
        if "faults" not in _COMPONENT.get(comp["type"], {"faults"}):
            raise UnknownComponentError(
                f"component {self.component!r} is a {comp['type']}, which takes no tooth faults",
                field=self.component, name=self.component, known=_geared(model))
        comp.setdefault("faults", []).append(self.to_spec())


def _geared(model: Model) -> list:
    return [c["name"] for c in model.spec["components"] if c["type"] in ("planetary", "spur")]


def _flatten_faults(faults) -> list:
    out = []
    for f in faults:
        if f is None:
            continue
        if isinstance(f, ToothFault):
            out.append(f)
        elif isinstance(f, Mapping):
            out.append(ToothFault.from_dict(f))
        elif isinstance(f, Iterable) and not isinstance(f, str):
            out.extend(_flatten_faults(f))
        else:
            raise ScenarioError(f"not a ToothFault: {f!r}", field="fault")
    return out
