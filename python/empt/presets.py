"""Ready-made models.

:func:`testbed` is the back-to-back planetary testbed of the thesis (Fig 5.8), built from the
shipped ``empt/data/testbed.toml``, which holds every one of its numbers.
"""

from __future__ import annotations

from importlib import resources
from typing import Any, Callable, Dict, Iterable, Mapping, Optional, Union

from . import _toml
from .errors import ScenarioError, UnknownComponentError
from .model import Model, ToothFault, _suggest

__all__ = ["testbed", "testbed_document", "apply_variants", "PRESETS", "CONDITIONS",
           "SPEED_PROFILES"]

_ROMAN = {"1": "I", "2": "II", "3": "III"}


def testbed_document() -> dict:
    """The parsed ``testbed.toml`` (components, conditions, speed profiles, run options)."""
    text = resources.files("empt").joinpath("data", "testbed.toml").read_text(encoding="utf-8")
    return _toml.loads(text)


def _names(table: str) -> tuple:
    return tuple(testbed_document().get(table, {}))


def testbed(
    condition: Union[str, int] = "I",
    fault: Union[None, ToothFault, Iterable[ToothFault]] = None,
    *,
    speed_profile: Optional[str] = None,
    **overrides: Any,
) -> Model:
    """The thesis testbed (Fig 5.8): drive PMSM, two planetary stages back to back, load PMSM.

    Components, in order: ``motor`` (PMSM, vector control), ``coupling1`` (motor to
    ``stage1.sun``), ``stage1`` (motor side), ``spline`` (rigid joint of ``stage1.carrier`` and
    ``stage2.carrier``), ``stage2`` (generator side, where the seeded annulus fault sits),
    ``coupling2`` (``stage2.sun`` to the generator), ``generator`` (PMSM into a resistive bank).

    Parameters
    ----------
    condition : {"I", "II", "III"} or {1, 2, 3}
        Operating condition of Table 5.4: I 600 rpm / 12.1 N.m, II 600 rpm / 4.2 N.m,
        III 1500 rpm / 12.7 N.m (drive speed command / torque absorbed by the load).
    fault : ToothFault or list of ToothFault, optional
        Tooth faults to seed, e.g. ``ToothFault(stage=2, gear="annulus", stiffness_drop=2e7)``.
    speed_profile : {"runup", "runup_rundown"}, optional
        Replace the constant speed command by the ramp of thesis §5.2.5.1: 300 rpm for 1 s,
        then to 2400 rpm over 20 s (``"runup_rundown"`` comes back down over another 20 s).
        Ramp timing is ours (the thesis gives none); the load keeps the condition's setting.
    **overrides
        Passed to :meth:`Model.with_overrides` (``coupling2__stiffness=6e4``, ...), after the
        condition and the faults.

    Returns
    -------
    Model
        named ``"testbed-I"`` etc., with default run options (4 s at 50 kHz) in
        ``model.simulation``.
    """
    doc = testbed_document()
    key = _ROMAN.get(str(condition), str(condition).upper())
    conditions = doc.get("conditions", {})
    if key not in conditions:
        raise ScenarioError(
            f"unknown testbed condition {condition!r}; conditions are {', '.join(conditions)}",
            field="condition", value=repr(condition), allowed=list(conditions))
    spec = {k: doc[k] for k in ("name", "components", "reference") if k in doc}
    model = Model(spec, simulation=doc.get("simulation", {}))
    model = apply_variants(model, doc, condition=key, speed_profile=speed_profile,
                           source="testbed.toml")
    suffix = f"-{speed_profile}" if speed_profile else ""
    model = model.with_overrides(name=f"testbed-{key}{suffix}")
    if fault is not None:
        model = model.with_faults(fault)
    if overrides:
        model = model.with_overrides(**overrides)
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
        model = model.with_overrides(flatten_overrides(sets[key], model))
    return model


def flatten_overrides(tree: Mapping[str, Any], model: Model) -> dict:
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


# Named test*, but not tests: keep pytest from collecting them where users import them.
testbed.__test__ = False  # type: ignore[attr-defined]
testbed_document.__test__ = False  # type: ignore[attr-defined]

#: Preset name -> builder, as used by scenario files (``[model] preset = "testbed"``).
PRESETS: Dict[str, Callable[..., Model]] = {"testbed": testbed}


def __getattr__(name: str):
    # Lazily read lists, so importing empt does not parse the TOML.
    if name == "CONDITIONS":
        return _names("conditions")
    if name == "SPEED_PROFILES":
        return _names("speed_profiles")
    raise AttributeError(name)
