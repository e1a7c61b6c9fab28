"""The exponential method from Python: the same run as DOPRI5 at a tight tolerance (an
independent method), the resonance-residual FI of its record, and the option's validation."""
import numpy as np
import pytest

import empt
from empt.errors import InvalidOptionError, ScenarioError

CH = ["generator.i_abc", "generator.encoder", "stage2.ring_planet1.force"]


@pytest.fixture(scope="module")
def runs():
    m = empt.testbed("I", fault=empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7))
    ref = empt.simulate(m, 0.6, 20000.0, method="dopri5", rtol=1e-10, channels=CH)
    exp = empt.simulate(m, 0.6, 20000.0, method="exponential", rtol=1e-6, channels=CH)
    return m, ref, exp


def test_matches_dopri5_at_1e_10(runs):
    _, ref, exp = runs
    for c in ("generator.i_abc", "stage2.ring_planet1.force"):
        a, b = np.asarray(exp[c]), np.asarray(ref[c])
        assert np.max(np.abs(a - b)) < 1e-6 * np.ptp(b), c
    assert exp.stats["method"] == "exponential"
    # one step per mesh switch, not per kHz mode
    assert exp.stats["steps"] * 10 < ref.stats["steps"]


def test_fault_indicator_matches(runs):
    m, ref, exp = runs
    op = m.operating_point
    kw = dict(mesh_frequency_hz=op["stage2.mesh_frequency_hz"], fault_frequency_hz=op["stage2.fault_frequency_hz"])
    fi_ref = empt.resonance_residual(ref["generator.i_abc"], ref["generator.encoder"], 20000.0, **kw).fi
    fi_exp = empt.resonance_residual(exp["generator.i_abc"], exp["generator.encoder"], 20000.0, **kw).fi
    assert abs(fi_exp - fi_ref) < 1e-3 * abs(fi_ref)


def test_method_is_validated():
    with pytest.raises(InvalidOptionError):
        empt.simulate("testbed", 0.01, 1000.0, method="expo")
    m = empt.Model(empt.testbed("I"), simulation={"method": "exponential"})
    assert empt.simulate(m, 0.01, 1000.0).stats["method"] == "exponential"
    with pytest.raises(ScenarioError, match="simulation.method"):
        empt.Model(empt.testbed("I"), simulation={"method": "exp"})
