"""Scenario files: presets with changes, full descriptions, round trips, errors."""
import math
import textwrap

import pytest

from empt.errors import ScenarioError, UnknownComponentError
from empt.model import Model, ToothFault
from empt.presets import testbed as make_testbed
from empt.scenario import dumps_toml, load_scenario, loads_scenario


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_preset_scenario(tmp_path):
    path = write(tmp_path, """
        [model]
        preset = "testbed"
        condition = "II"
        [model.overrides]
        "coupling2.stiffness" = 6e4
        generator__drive__torque = 4.0
        [model.overrides.stage2.ring_mesh.stiffness]
        k_min = 1.3e8
        [[model.faults]]
        stage = 2
        gear = "annulus"
        stiffness_drop = [3e7, 2e7]
        [simulation]
        duration = 2.0
        method = "galpha"
        channels = ["generator.i_q", "generator.speed"]
    """)
    m = load_scenario(path)
    expected = make_testbed("II", fault=ToothFault(stiffness_drop=(3e7, 2e7)),
                            **{"coupling2.stiffness": 6e4, "generator.drive.torque": 4.0,
                               "stage2.ring_mesh.stiffness.k_min": 1.3e8})
    assert m.spec == expected.spec
    assert m["stage2"]["ring_mesh"]["stiffness"]["k_max"] == 2e8
    # [simulation] updates the preset's defaults
    assert m.simulation == {"duration": 2.0, "fs": 50000.0, "method": "galpha",
                            "channels": ["generator.i_q", "generator.speed"]}


def test_preset_with_speed_profile(tmp_path):
    m = load_scenario(write(tmp_path, """
        [model]
        preset = "testbed"
        condition = "III"
        speed_profile = "runup"
    """))
    assert m["motor"]["drive"]["speed"]["kind"] == "ramp"
    assert m["generator"]["drive"]["torque"] == 12.7


def test_shipped_testbed_toml_loads_as_scenario():
    from importlib import resources

    path = resources.files("empt").joinpath("data", "testbed.toml")
    with resources.as_file(path) as p:
        m = load_scenario(p)
    assert m.spec["components"] == make_testbed().spec["components"]
    assert m.simulation == {"duration": 4.0, "fs": 50000.0}


def test_full_description_with_conditions(tmp_path):
    path = write(tmp_path, """
        name = "two-inertia"
        [[components]]
        type = "inertia"
        name = "a"
        inertia = 1.0
        [[components]]
        type = "inertia"
        name = "b"
        inertia = 2.0
        [[components]]
        type = "coupling"
        name = "shaft"
        between = ["a", "b"]
        stiffness = 100.0
        [conditions.stiff]
        "shaft.stiffness" = 1000.0
        [model]
        condition = "stiff"
        [model.overrides]
        b.inertia = 3.0
    """)
    m = load_scenario(path)
    assert m.name == "two-inertia" and m.components == ["a", "b", "shaft"]
    assert m["shaft"]["stiffness"] == 1000.0 and m["b"]["inertia"] == 3.0
    assert m.simulation == {}


@pytest.mark.parametrize("model", [
    make_testbed(),
    make_testbed("III", fault=[ToothFault(stiffness_drop=(3e7, 2e7)),
                               ToothFault(stage=1, gear="sun", tooth=3, stiffness_drop=1e7)],
                 speed_profile="runup_rundown"),
    make_testbed(**{"motor.drive.speed_kp": 0.5, "generator.drive.resistance": 16.69,
                    "stage2.ring_mesh.transmission_error": [{"amplitude": 1e-6, "harmonic": 1.0}],
                    "stage2.sun_mesh.stiffness": {"kind": "table", "phase": [0.0, 0.6],
                                                  "k": [2e8, 1.4e8]}}),
], ids=["healthy", "faults-profile", "edited"])
def test_save_then_load_round_trip(tmp_path, model):
    path = tmp_path / "m.toml"
    model.save(path)
    again = load_scenario(path)
    assert again.spec == model.spec
    assert again.simulation == model.simulation
    assert again == model
    json_path = tmp_path / "m.json"
    model.save(json_path)
    assert load_scenario(json_path).spec == model.spec


def test_dumps_toml_values():
    from empt.scenario import _toml as tomllib

    doc = {"a": 1, "b": 2.5e-9, "c": "x \"q\" \\ y", "d": [1.0, 2.0], "e": True,
           "f": {"g": {"h": 1}}, "i": [{"j": 1}, {"j": 2}], "k": [], "n": None,
           "dotted.key": 3, "m": [[1.0, 2.0, 3.0]], "inf": math.inf}
    back = tomllib.loads(dumps_toml(doc))
    doc.pop("n")
    assert back == doc
    assert isinstance(back["b"], float) and isinstance(back["a"], int)


@pytest.mark.parametrize("text, exc, word", [
    ('[model]\npreset = "testbed"\nconditon = "I"\n', ScenarioError, "conditon"),
    ('[model]\npreset = "testbench"\n', ScenarioError, "testbench"),
    ('[model]\npreset = "testbed"\ncondition = "V"\n', ScenarioError, "V"),
    ('[model]\npreset = "testbed"\n[simulation]\nfps = 1.0\n', ScenarioError, "fps"),
    ('[modle]\npreset = "testbed"\n', ScenarioError, "modle"),
    ('[model]\npreset = "testbed"\n[model.overrides]\n"coupling9.stiffness" = 1.0\n',
     UnknownComponentError, "coupling9"),
    ('[model]\npreset = "testbed"\n[model.overrides]\n"coupling2.stifnes" = 1.0\n',
     ScenarioError, "stifnes"),
    ('[model]\npreset = "testbed"\n[[model.faults]]\nstage = 2\ndrop = 1.0\n', ScenarioError, "drop"),
    ('[model]\npreset = "testbed"\n[[model.faults]]\nstage = 7\n', UnknownComponentError, "stage7"),
    ('name = "x"\n', ScenarioError, "components"),
    ('x = [1,\n', ScenarioError, "TOML"),
])
def test_scenario_errors_name_the_key(text, exc, word):
    with pytest.raises(exc, match=word):
        loads_scenario(text)


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="nope.toml"):
        load_scenario(tmp_path / "nope.toml")


def test_model_load_alias(tmp_path):
    path = tmp_path / "m.toml"
    make_testbed("II").save(path)
    assert load_scenario(path) == make_testbed("II")


def test_shipped_scenarios_load():
    from importlib import resources

    files = [p for p in resources.files("empt").joinpath("data").iterdir()
             if p.name.endswith(".toml")]
    assert {"testbed.toml", "testbed-cracked.toml", "testbed-runup.toml"} <= {p.name for p in files}
    for p in files:
        with resources.as_file(p) as path:
            m = load_scenario(path)
        assert m.components[0] == "motor" and m.simulation["fs"] > 0
    with resources.as_file(resources.files("empt").joinpath("data", "testbed-cracked.toml")) as p:
        cracked = load_scenario(p)
    assert cracked["stage2"]["faults"] == [
        {"gear": "annulus", "tooth": 0, "planet": 1, "stiffness_drop": [3e7, 2e7]}]


try:
    from hypothesis import given, settings, strategies as st
except ImportError:  # hypothesis is in the "test" extra; the rest of this file does not need it
    st = None

if st is not None:
    _scalars = st.one_of(st.integers(-2**62, 2**62), st.floats(allow_nan=False),
                         st.text(max_size=8), st.booleans())
    _keys = st.text(min_size=1, max_size=6)
    _docs = st.recursive(
        st.dictionaries(_keys, _scalars, max_size=4),
        lambda inner: st.dictionaries(
            _keys, st.one_of(_scalars, inner, st.lists(inner, min_size=1, max_size=3),
                             st.lists(st.floats(allow_nan=False), max_size=3)), max_size=4),
        max_leaves=12)

    @settings(max_examples=150, deadline=None)
    @given(_docs)
    def test_dumps_toml_round_trips(doc):
        from empt.scenario import _toml as tomllib

        assert tomllib.loads(dumps_toml(doc)) == doc
