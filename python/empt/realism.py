"""What a real rig adds to the ideal simulated testbed, as composable options.

Two kinds of imperfection, kept apart because they live in different places:

* **In the machine** (the model): gear manufacturing errors as static transmission-error terms on
  the meshes (:func:`manufacturing_errors`). A healthy gearbox then has low-frequency lines and
  sidebands of its own, as every real one does. The core integrates them (``transmission_error``
  of ``crates/empt_core/src/spec.rs``); Python only writes the terms into the model description.
* **In the measurement** (the record): PMSM structural harmonics in the current, sensor noise at a
  given SNR, ADC quantisation and the 5000-PPR encoder (:func:`measure`), each one of the seeded
  Rust helpers of :mod:`empt.detect`.

>>> import empt, empt.realism as rl
>>> model = rl.manufacturing_errors(empt.testbed("I"), seed=1)            # doctest: +SKIP
>>> res = empt.simulate(model, 4.0, 50_000, channels=rl.MEASURE_CHANNELS)  # doctest: +SKIP
>>> current, angle = rl.measure(res, snr_db=50, adc_bits=16, seed=1)        # doctest: +SKIP

Defaults, and why
-----------------
The thesis gives no number for any of these; the defaults are typical values for the hardware
class of the testbed (a 4 kW PMSM, module-2 gears, a 16-bit DAQ, a 5000-PPR encoder). They are
assumptions, stated here and in docs/thesis-reproduction.md, not fits to the thesis's results.

================================  ===========  =====================================================
option                            default      reason
================================  ===========  =====================================================
``sun_eccentricity``              0.5 um       ISO 1328 grade 6-7, d = 56 mm: run-out tolerance
                                               F_r ~ 10-20 um, an eccentricity of ~ 5 um on a
                                               part. Only its unequally shared part survives the
                                               planet phasing torsionally (below): 10 %, the
                                               load-sharing imbalance of a 4-planet set (AGMA 6123
                                               K_gamma ~ 1.1-1.25).
``carrier_eccentricity``          0.5 um       same class and reasoning, carrier pin circle / ring.
``pitch_error``                   0.1 um       cumulative (long-wave) pitch error F_p ~ 1 um x 10 %,
                                               harmonics 2..6 of each rotation, amplitude
                                               ``pitch_error / h``.
``planet_runout``                 0.2 um       planet run-out, once per planet revolution, 10 % of
                                               ~ 2 um.
``snr_db``                        60 dB        broadband floor of a current probe + 16-bit DAQ
                                               chain (noise rms 0.1 % of the phase-current rms).
``adc_bits`` / ``full_scale``     16, 10 A     a 16-bit +-10 V DAQ behind a 1 V/A probe.
``encoder_ppr``                   5000         the testbed's encoder (thesis §5.1.4).
``MACHINE_HARMONICS_REL``         see below    0.05-0.5 % of the fundamental current.
================================  ===========  =====================================================

Transmission-error rotations. On a sun-planet mesh the sun's eccentricity is seen along a line of
action that turns with the carrier, so it modulates the mesh once per sun revolution *relative to
the carrier*: harmonic ``1/N_s`` of the mesh rotation (``f_GM/N_s = f_s - f_c``). On a ring-planet
mesh the carrier's (and the fixed ring's) eccentricity is seen once per carrier revolution
(rotation ``"carrier"``, ``f_c``); planet run-out once per planet revolution relative to the
carrier (harmonic ``1/N_p`` of the mesh). Writing them as fractions of the mesh rotation uses only
tooth counts from the description; the core turns them into frequencies.

Planet phasing. ``transmission_error`` is a property of a stage's ``sun_mesh`` / ``ring_mesh``:
the core applies the same terms to every planet. A geometric eccentricity would reach planet ``i``
shifted by its position ``psi_i``, and in a purely torsional model the P contributions then cancel
at every harmonic that is not a multiple of P; on a real rig they survive through unequal load
sharing and the translational motion this model does not have. The in-phase terms stand for that
surviving part, which is why the default amplitudes are a tenth of the tolerance values.
"""

from __future__ import annotations

import copy
from typing import Dict, Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np

from . import detect as _det
from .model import Model

__all__ = ["manufacturing_errors", "measure", "machine_harmonic_amplitudes",
           "MACHINE_HARMONICS_REL", "MEASURE_CHANNELS", "DEFAULTS"]

#: Relative (to the mean dq current magnitude) 0-pk amplitudes of the PMSM structural harmonics,
#: orders of f_e as they appear in the dq spectrum (thesis §5.2.5.2, docs/model.md detection). The
#: thesis shows them in Fig 5.20 without numbers; these decay from 0.5 % (orders 1-2: residual
#: unbalance and eccentricity of the machine) to 0.05 % (slot and saturation harmonics 12-24),
#: the usual range for a small industrial PMSM. Orders 21 and 24 land at 420 and 480 Hz in
#: condition I, inside the 400-500 Hz band: the pipeline must zero them.
MACHINE_HARMONICS_REL: Dict[float, float] = {
    1: 5e-3, 2: 5e-3, 3: 2e-3, 4: 2e-3, 6: 2e-3,
    12: 1e-3, 14: 5e-4, 16: 5e-4, 18: 5e-4, 21: 5e-4, 24: 5e-4,
}

#: Channels :func:`measure` needs (pass to ``empt.simulate(..., channels=MEASURE_CHANNELS)``).
MEASURE_CHANNELS = ("generator.i_abc", "generator.theta", "generator.i_d", "generator.i_q")

#: Every default of this module, for reports.
DEFAULTS = {
    "sun_eccentricity": 0.5e-6, "carrier_eccentricity": 0.5e-6, "pitch_error": 0.1e-6,
    "pitch_harmonics": 6, "planet_runout": 0.2e-6,
    "snr_db": 60.0, "adc_bits": 16, "full_scale": 10.0, "encoder_ppr": 5000,
}


def _planetary_names(model: Model, stages: Optional[Iterable[str]]) -> list:
    names = [c["name"] for c in model.spec["components"] if c.get("type") == "planetary"]
    if stages is None:
        return names
    wanted = [s if isinstance(s, str) else f"stage{s}" for s in stages]
    for s in wanted:
        model.component(s)  # UnknownComponentError with the known names
    return [s for s in wanted if s in names]


def manufacturing_errors(
    model: Model,
    *,
    sun_eccentricity: float = DEFAULTS["sun_eccentricity"],
    carrier_eccentricity: float = DEFAULTS["carrier_eccentricity"],
    pitch_error: float = DEFAULTS["pitch_error"],
    pitch_harmonics: int = DEFAULTS["pitch_harmonics"],
    planet_runout: float = DEFAULTS["planet_runout"],
    stages: Optional[Iterable[str]] = None,
    seed: int = 0,
    replace: bool = True,
) -> Model:
    """A copy of ``model`` whose planetary meshes carry static transmission-error terms.

    Parameters
    ----------
    model : Model
        Any model; every ``planetary`` component (or those named in ``stages``) is given terms.
    sun_eccentricity : float
        m. Sun eccentricity: ``e sin(theta_s,rel + phi)`` on the sun-planet meshes, once per sun
        revolution relative to the carrier (harmonic ``1/N_s`` of the mesh rotation).
    carrier_eccentricity : float
        m. Carrier / ring eccentricity on the ring-planet meshes, once per carrier revolution
        (rotation ``"carrier"``).
    pitch_error : float
        m. Cumulative pitch error: harmonics ``h = 2..pitch_harmonics`` of the same two
        rotations with amplitude ``pitch_error / h`` (the long-wave part of ISO 1328 F_p). The
        ``h = P`` term of the carrier reaches the fault frequency ``P f_c`` of an annulus crack:
        a healthy gearbox has a line where the existing indicator looks.
    pitch_harmonics : int
        Highest pitch-error harmonic (>= 2 to have any).
    planet_runout : float
        m. Planet run-out on both meshes of each planet, once per planet revolution relative to
        the carrier (harmonic ``1/N_p`` of the mesh rotation).
    stages : iterable of str, optional
        Planetary components to modify (default all).
    seed : int
        Phases are drawn uniformly in [0, 2 pi) from ``numpy.random.default_rng(seed)`` (PCG64),
        per stage and term: the two stages of the testbed are different parts.
    replace : bool
        Replace existing ``transmission_error`` terms (default) or append to them.

    Returns
    -------
    Model
        A new model; the input is not changed. Amplitudes scale linearly: doubling every
        amplitude with the same seed doubles every term.
    """
    for name, value in (("sun_eccentricity", sun_eccentricity),
                        ("carrier_eccentricity", carrier_eccentricity),
                        ("pitch_error", pitch_error), ("planet_runout", planet_runout)):
        if not np.isfinite(value) or value < 0:
            from .errors import InvalidOptionError
            raise InvalidOptionError(f"{name} must be finite and >= 0, got {value!r}",
                                     field=name, value=value, allowed=">= 0")
    out = Model(copy.deepcopy(model.spec), simulation=copy.deepcopy(dict(model.simulation)))
    rng = np.random.default_rng(seed)
    for stage in _planetary_names(out, stages):
        comp = out.component(stage)
        ns, np_ = float(comp["teeth_sun"]), float(comp["teeth_planet"])
        # draw every phase whether or not its amplitude is zero, so that one seed gives the
        # same phases for any set of amplitudes (linearity across calls)
        n_pitch = max(int(pitch_harmonics) - 1, 0)
        ph_sun, ph_car = rng.uniform(0, 2 * np.pi, 2)
        ph_pitch_sun = rng.uniform(0, 2 * np.pi, n_pitch)
        ph_pitch_car = rng.uniform(0, 2 * np.pi, n_pitch)
        ph_planet = rng.uniform(0, 2 * np.pi)
        sun_terms, ring_terms = [], []
        if sun_eccentricity > 0:
            sun_terms.append({"amplitude": sun_eccentricity, "harmonic": 1.0 / ns,
                              "phase": float(ph_sun), "rotation": "mesh"})
        if carrier_eccentricity > 0:
            ring_terms.append({"amplitude": carrier_eccentricity, "harmonic": 1.0,
                               "phase": float(ph_car), "rotation": "carrier"})
        if pitch_error > 0:
            for j, h in enumerate(range(2, int(pitch_harmonics) + 1)):
                sun_terms.append({"amplitude": pitch_error / h, "harmonic": h / ns,
                                  "phase": float(ph_pitch_sun[j]), "rotation": "mesh"})
                ring_terms.append({"amplitude": pitch_error / h, "harmonic": float(h),
                                   "phase": float(ph_pitch_car[j]), "rotation": "carrier"})
        if planet_runout > 0:
            for terms in (sun_terms, ring_terms):
                terms.append({"amplitude": planet_runout, "harmonic": 1.0 / np_,
                              "phase": float(ph_planet), "rotation": "mesh"})
        for mesh, terms in (("sun_mesh", sun_terms), ("ring_mesh", ring_terms)):
            spec = comp.setdefault(mesh, {})
            old = [] if replace else list(spec.get("transmission_error", []))
            spec["transmission_error"] = old + terms
    return out


def machine_harmonic_amplitudes(current_magnitude: float,
                                relative: Optional[Mapping[float, float]] = None
                                ) -> Tuple[list, list]:
    """``(orders, amplitudes)`` in A of the structural harmonics for a given dq current (A)."""
    rel = MACHINE_HARMONICS_REL if relative is None else relative
    orders = sorted(float(h) for h in rel)
    return orders, [float(rel[h]) * float(current_magnitude) for h in sorted(rel)]


def measure(
    result,
    *,
    snr_db: Optional[float] = DEFAULTS["snr_db"],
    adc_bits: Optional[int] = DEFAULTS["adc_bits"],
    full_scale: float = DEFAULTS["full_scale"],
    encoder_ppr: Optional[int] = DEFAULTS["encoder_ppr"],
    machine_harmonics: Optional[Mapping[float, float]] = MACHINE_HARMONICS_REL,
    machine: str = "generator",
    pole_pairs: int = 2,
    start: Optional[float] = None,
    seed: int = 0,
) -> Tuple[np.ndarray, np.ndarray]:
    """The phase currents and rotor angle a data logger would record from a simulated run.

    Applied in the order of the physical chain: structural harmonics (in the machine), then
    sensor noise, then the ADC; the angle through the encoder. Any step is skipped with ``None``.

    Parameters
    ----------
    result : SimulationResult
        With ``<machine>.i_abc`` and ``<machine>.theta`` (see :data:`MEASURE_CHANNELS`).
    snr_db : float or None
        White Gaussian noise per phase at this SNR relative to the phase's mean-square
        (:func:`empt.add_white_noise`).
    adc_bits, full_scale : int or None, float
        Mid-tread ADC over ``[-full_scale, full_scale]`` A (:func:`empt.quantize_adc`).
    encoder_ppr : int or None
        Encoder counts per revolution (:func:`empt.quantize_encoder`); None keeps the exact angle.
    machine_harmonics : mapping order -> relative amplitude, or None
        Harmonics of f_e as seen in dq, amplitude relative to the mean ``|i_dq|``
        (:data:`MACHINE_HARMONICS_REL`); phases drawn from ``seed``.
    machine : str
        The PMSM whose current is measured.
    pole_pairs : int
        Of that machine (electrical angle = pole_pairs x mechanical angle).
    start : float, optional
        Drop the record before this time (s), e.g. the start-up transient.
    seed : int
        One seed for every random draw (harmonic phases, noise), split into streams.

    Returns
    -------
    current : ndarray (n, 3)
    angle : ndarray (n,)
        Mechanical angle, rad (encoder-quantised unless ``encoder_ppr`` is None).
    """
    part = result.window(start) if start is not None else result
    current = np.array(part[f"{machine}.i_abc"], dtype=np.float64)
    theta = np.asarray(part[f"{machine}.theta"], dtype=np.float64)
    rng = np.random.default_rng(seed)
    if machine_harmonics:
        theta_e = pole_pairs * theta
        dq = _det.abc_to_dq(current, theta_e)
        magnitude = float(np.mean(np.hypot(dq[:, 0], dq[:, 1])))
        orders, amps = machine_harmonic_amplitudes(magnitude, machine_harmonics)
        phases = rng.uniform(0, 2 * np.pi, len(orders))
        current = _det.inject_machine_harmonics(current, theta_e, orders, amps, phases, frame="dq")
    if snr_db is not None:
        current = _det.add_white_noise(current, float(snr_db), seed=int(rng.integers(2**31)))
    if adc_bits is not None:
        current = _det.quantize_adc(current, bits=int(adc_bits), full_scale=float(full_scale))
    angle = theta if encoder_ppr is None else _det.quantize_encoder(theta, ppr=int(encoder_ppr))
    return current, angle
