"""Type stub of the compiled core ``empt._empt`` (crates/empt_py).

Every function takes the model as JSON (``json.dumps(model.spec)``, the schema of
``crates/empt_core/src/spec.rs``) and raises the typed exceptions of :mod:`empt.errors`.
The signal-processing and rattle bindings are stubbed by their own sections below as they land.
"""

from typing import Any, Callable, Dict, List, Optional, Sequence, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str

class _ComponentInfo(TypedDict):
    name: str
    type: str

class _Validation(TypedDict):
    dofs: List[str]
    ports: Dict[str, str]
    channels: List[str]
    components: List[_ComponentInfo]
    operating_point: Dict[str, float]

def validate(spec_json: str) -> _Validation:
    """Parse, validate and assemble a model; report its DOFs (after rigid joints merge), ports
    (port name -> DOF name), output channels, components and steady operating point
    (``motor.speed_rpm``, ``generator.torque``, ``generator.i_d``, ``generator.i_q``,
    ``generator.resistance``, ``stageN.mesh_frequency_hz``, ``stageN.fault_frequency_hz``, ...).

    Raises ``ParseError``, ``InvalidParameterError``, ``UnknownComponentError``,
    ``ToothCountError``, ``ConnectivityError``, ``SteadyStateError``.
    """

def simulate(
    spec_json: str,
    duration: float,
    fs: float,
    dt: Optional[float] = None,
    method: Optional[str] = None,
    channels: Optional[Sequence[str]] = None,
    rtol: Optional[float] = None,
    progress: Optional[Callable[[float], None]] = None,
) -> Dict[str, npt.NDArray[np.float64]]:
    """Integrate for ``duration`` s, output sampled at ``fs`` Hz.

    ``method`` is ``"galpha"`` or ``"dopri5"`` (None: default); ``channels`` None gives the
    default set. ``progress(fraction)`` is called periodically; raising ``KeyboardInterrupt`` in
    it cancels (``CancelledError``). Returns ``"t"`` and one array per channel: 1-D, except
    ``X.i_abc`` (n, 3) and ``X.v_dq`` (n, 2).

    Raises ``ModelError`` subclasses, ``InvalidOptionError``, ``UnknownChannelError``,
    ``StepSizeTooSmallError``, ``NewtonError``, ``DivergedError``, ``CancelledError``.
    """

class _TwoMass(TypedDict):
    j_eq: float
    j_l: float
    k: float
    f_n_hz: float

class _Modes(TypedDict, total=False):
    frequencies_hz: npt.NDArray[np.float64]
    shapes: npt.NDArray[np.float64]
    labels: List[str]
    dofs: List[str]
    two_mass: _TwoMass
    kinetic_fractions: npt.NDArray[np.float64]

def modes(spec_json: str) -> _Modes:
    """Modes at mean mesh stiffness: ascending frequencies (rigid mode included), mass-normalised
    shapes (ndof x nmodes), labels, DOF names, the two-mass reduction (5.6-5.9)."""

def frf(
    spec_json: str, input_port: str, freqs_hz: npt.ArrayLike
) -> Dict[str, npt.NDArray[np.complex128]]:
    """Linearised response to a unit torque at ``input_port``: complex arrays per output
    (``generator.speed``, ``generator.i_q``, ``generator.i_d``)."""

def two_mass_tf(spec_json: str, freqs_hz: npt.ArrayLike) -> Dict[str, npt.NDArray[np.complex128]]:
    """Two-mass transfer functions: ``G1`` (5.8) and ``G2`` (5.17)."""

def __getattr__(name: str) -> Any: ...  # bindings of the signal and rattle modules
