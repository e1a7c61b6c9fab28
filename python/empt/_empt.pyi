"""Type stub of the compiled core ``empt._empt`` (crates/empt_py).

Every function that takes a model takes it built (:class:`BuiltModel`, ``Model.built()``) or as
JSON (``json.dumps(model.spec)``, the schema of ``crates/empt_core/src/spec.rs``), and raises the typed exceptions of :mod:`empt.errors`.
The signal-processing and rattle bindings are stubbed by their own sections below as they land.
"""

from typing import Tuple, Any, Callable, Dict, List, Optional, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

class BuiltModel:
    """A model description assembled once by the core (``Model.built()``)."""
    def __init__(self, spec_json: str) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def n_states(self) -> int: ...
    @property
    def json(self) -> str: ...

#: a built model, or the JSON text of a description (built by the call)
ModelArg = Union[BuiltModel, str]

class _ComponentInfo(TypedDict):
    name: str
    type: str

class _Validation(TypedDict):
    dofs: List[str]
    ports: Dict[str, str]
    channels: List[str]
    components: List[_ComponentInfo]
    operating_point: Dict[str, float]

def validate(model: ModelArg) -> _Validation:
    """Parse, validate and assemble a model; report its DOFs (after rigid joints merge), ports
    (port name -> DOF name), output channels, components and steady operating point
    (``motor.speed_rpm``, ``generator.torque``, ``generator.i_d``, ``generator.i_q``,
    ``generator.resistance``, ``stageN.mesh_frequency_hz``, ``stageN.fault_frequency_hz``, ...).

    Raises ``ParseError``, ``InvalidParameterError``, ``UnknownComponentError``,
    ``ToothCountError``, ``ConnectivityError``, ``SteadyStateError``.
    """

def simulate(
    model: ModelArg,
    duration: float,
    fs: float,
    dt: Optional[float] = None,
    method: Optional[str] = None,
    channels: Optional[Sequence[str]] = None,
    rtol: Optional[float] = None,
    progress: Optional[Callable[[float], None]] = None,
    initial: Optional[Sequence[Tuple[str, float, float]]] = None,
    settle: float = 0.0,
) -> Dict[str, npt.NDArray[np.float64]]:
    """Integrate for ``duration`` s, output sampled at ``fs`` Hz, after ``settle`` s of pre-roll
    that are simulated before ``t = 0`` and not recorded.

    ``method`` is ``"galpha"`` or ``"dopri5"`` (None: default); ``channels`` None gives the
    default set. ``progress(fraction)`` is called periodically; raising ``KeyboardInterrupt`` in
    it cancels (``CancelledError``). Returns ``"t"`` and one array per channel: 1-D, except
    ``X.i_abc`` (n, 3) and ``X.v_dq`` (n, 2).

    Raises ``ModelError`` subclasses, ``InvalidOptionError``, ``UnknownChannelError``,
    ``StepSizeTooSmallError``, ``NewtonError``, ``DivergedError``, ``CancelledError``.
    """

def settle_time(model: ModelArg) -> Tuple[float, float, bool]:
    """Pre-roll for a settled record: (seconds, slowest decay rate 1/s, capped at 10 s)."""
    ...

class MatchedFilter:
    """Whitened matched filter with template ``faulty - healthy`` (``segments`` equal parts)."""
    def __init__(self, healthy: npt.ArrayLike, faulty: npt.ArrayLike, segments: int = 1) -> None: ...
    def apply(self, record: npt.ArrayLike) -> Tuple[float, float, float, float]:
        """(fraction, statistic, sigma, d_prime) of a record on the template's grid."""
        ...
    def __len__(self) -> int: ...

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

def modes(model: ModelArg, coupling: Optional[str] = ...) -> _Modes:
    """Modes at mean mesh stiffness: ascending frequencies (rigid mode included), mass-normalised
    shapes (ndof x nmodes), labels, DOF names, the two-mass reduction (5.6-5.9)."""

def frf(model: ModelArg, input_port: str, freqs_hz: npt.ArrayLike) -> Dict[str, Any]:
    """Linearised response to a unit torque at ``input_port``: ``{"freqs_hz", "input",
    "outputs": {name: complex array}}``, outputs every DOF's ``X.speed`` and every machine's
    ``X.i_d``, ``X.i_q``."""

def two_mass_tf(model: ModelArg, freqs_hz: npt.ArrayLike, coupling: Optional[str] = ...,
                machine: str = ..., xi: float = ...) -> Dict[str, Any]:
    """Two-mass reduction: ``g1`` (5.8), ``g2`` (5.17) complex arrays, ``j_eq``, ``j_l``, ``k``,
    ``f_n_hz``, ``coupling``."""

# signal processing (python/empt/detect.py wraps these)
class ResonanceResidual:
    """Fig 5.13 pipeline. Keywords (all optional but one of mesh_frequency_hz / mesh_order):
    mesh_frequency_hz, mesh_order, fault_frequency_hz, fault_order, band_hz, band_center_hz,
    band_half_width_hz, machine_harmonics, n_mesh_harmonics, zero_width, samples_per_rev,
    n_revs, nominal_speed_hz, n_sidebands, pole_pairs, component, period_revs (gearbox period,
    revolutions of the measured shaft: whole-period window and TSA period), comb_band_hz
    ((lo, hi) Hz of the fault-order comb statistic; default band_hz), encoder_counts_per_rev
    (the angle is an encoder count: smoothed by angle_from_encoder, its first and last
    half-window left out)."""
    def __init__(self, fs: float, *args: Any, period_revs: Optional[float] = ...,
                 comb_band_hz: Optional[tuple[float, float]] = ...,
                 encoder_counts_per_rev: Optional[int] = ..., **kwargs: Any) -> None: ...
    def run(self, *args: Any, **kwargs: Any) -> Dict[str, Any]:
        """Result dict: fi, fi_existing, peak_to_peak, fault_amplitude, amplitude (bin k at
        shaft order k / params["n_revs"]: ResidualResult.orders and .spectrum compute the axes
        on first use), filtered_amplitude, theta0, residual, mesh_amplitudes, sidebands,
        band_sidebands, mesh_harmonics_used (list of 1-based harmonics in the (5.18) sum),
        coincidences (list of {bin, order, lines: ["mesh:2", "machine:21", "fault",
        "sideband:1:+3"]}), fi_tsa, peak_to_peak_tsa, residual_tsa, comb_statistic, comb_lines,
        comb_noise_bins, comb_p_value, comb_orders, params (adds period_revs, tsa_period_revs,
        n_periods, band_bins, comb_band_hz, comb_band_bins)."""
def abc_to_dq(*args: Any, **kwargs: Any) -> Any: ...
def dq_to_abc(*args: Any, **kwargs: Any) -> Any: ...
def residual_to_time(*args: Any, **kwargs: Any) -> Any: ...
def amplitude_spectrum(*args: Any, **kwargs: Any) -> Any: ...
def order_resample(*args: Any, **kwargs: Any) -> Any: ...
def angle_from_tacho(*args: Any, **kwargs: Any) -> Any: ...
def angle_from_encoder_counts(*args: Any, **kwargs: Any) -> Any: ...
def angle_from_encoder(angle: npt.ArrayLike, *, counts_per_rev: int) -> npt.NDArray[np.float64]: ...
def add_white_noise(*args: Any, **kwargs: Any) -> Any: ...
def quantize_adc(*args: Any, **kwargs: Any) -> Any: ...
def quantize_encoder(*args: Any, **kwargs: Any) -> Any: ...
def inject_harmonics(*args: Any, **kwargs: Any) -> Any: ...
def spur_mesh_frequency(*args: Any, **kwargs: Any) -> float: ...
def planetary_mesh_frequency(*args: Any, **kwargs: Any) -> float: ...
def planetary_frequencies(*args: Any, **kwargs: Any) -> Dict[str, float]: ...
def bearing_frequencies(*args: Any, **kwargs: Any) -> Dict[str, float]: ...

# mesh stiffness from gear geometry (python/empt/gears.py wraps this)
def gear_mesh_stiffness(*args: Any, **kwargs: Any) -> Dict[str, Any]: ...

# gear rattle (python/empt/rattle.py wraps these)
def rattle_analysis(*args: Any, **kwargs: Any) -> Dict[str, Any]: ...
def rattle_rms_indicator(*args: Any, **kwargs: Any) -> float: ...
def rattle_first_impact_rms(*args: Any, **kwargs: Any) -> float: ...
def rattle_mesh_damping(*args: Any, **kwargs: Any) -> float: ...
def spur_base_radius(*args: Any, **kwargs: Any) -> float: ...
def rattle_critical_deceleration(*args: Any, **kwargs: Any) -> float: ...
def drag_torque(*args: Any, **kwargs: Any) -> Any: ...
def rattle_impact_response(*args: Any, **kwargs: Any) -> Any: ...
def rattle_statistics(*args: Any, **kwargs: Any) -> Dict[str, Any]: ...

# Monte Carlo sweeps (python/empt/sweep/ wraps these; errors come as empt.sweep.Sweep*Error)
class SweepKernel:
    def __init__(self, *args: Any, **kwargs: Any) -> None: ...
class SweepJob:
    def __init__(self, *args: Any, **kwargs: Any) -> None: ...
def sweep_run_seed(master: int, index: int) -> int: ...

# resumable runs, inputs and channel units (python/empt/fmi.py wraps these)
class Session:
    def __init__(self, model: ModelArg, method: Optional[str] = ..., rtol: Optional[float] = ...,
                 settle: float = ..., duration: float = ...,
                 inputs: Optional[List[Tuple[str, float]]] = ...) -> None: ...
    @property
    def time(self) -> float: ...
    def advance_to(self, t: float) -> None: ...
    def set_input(self, name: str, value: float) -> None: ...
    def values(self, channels: List[str]) -> List[float]: ...
    def stats(self) -> Dict[str, int]: ...
def model_inputs(model: ModelArg) -> List[Dict[str, Any]]: ...
def channel_units(model: ModelArg) -> List[Tuple[str, int, str, bool]]: ...
def source_dir() -> str: ...
