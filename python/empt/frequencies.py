"""Characteristic fault frequencies (numbers computed in Rust, ``empt_core::freq``).

Shaft speeds are in rev/s (Hz); results in Hz.
"""
from __future__ import annotations

from . import _empt

__all__ = [
    "spur_mesh_frequency",
    "planetary_mesh_frequency",
    "planetary_fault_frequencies",
    "bearing_frequencies",
]


def spur_mesh_frequency(n_teeth: int, shaft_hz: float) -> float:
    """Mesh frequency ``N f`` of a gear with ``n_teeth`` on a shaft at ``shaft_hz``."""
    return _empt.spur_mesh_frequency(int(n_teeth), float(shaft_hz))


def planetary_mesh_frequency(n_sun: int, n_ring: int, sun_hz: float) -> float:
    """Mesh frequency of a fixed-ring planetary stage driven by the sun.

    ``f_c = f_s N_s / (N_s + N_r)``, ``f_mesh = N_r f_c``. The testbed (28/84 teeth, 600 rpm)
    gives 210 Hz (Table 5.4).
    """
    return _empt.planetary_mesh_frequency(int(n_sun), int(n_ring), float(sun_hz))


def planetary_fault_frequencies(n_sun: int, n_planet: int, n_ring: int, n_planets: int, sun_hz: float) -> dict:
    """Frequencies of a fixed-ring planetary stage with sun input.

    Returns
    -------
    dict
        ``sun_hz``, ``carrier_hz`` (``f_s N_s/(N_s+N_r)``), ``mesh_hz`` (``N_r f_c``),
        ``planet_hz`` (planet spin relative to the carrier, ``f_mesh/N_p``),
        ``annulus_fault_hz`` (``P f_c``: each planet passes a damaged annulus tooth once per
        carrier revolution), ``sun_fault_hz`` (``P (f_s - f_c)``), ``planet_fault_hz``
        (``f_mesh/N_p``: a tooth damaged on one flank meets one gear once per planet revolution)
        and ``planet_fault_two_flank_hz`` (twice that: damage meeting both sun and ring).
    """
    return _empt.planetary_frequencies(int(n_sun), int(n_planet), int(n_ring), int(n_planets), float(sun_hz))


def bearing_frequencies(
    n_balls: int, ball_diameter: float, pitch_diameter: float, contact_angle: float = 0.0, shaft_hz: float = 1.0
) -> dict:
    """Rolling-bearing defect frequencies (outer race fixed, inner race at ``shaft_hz``).

    With ``g = d/D cos(alpha)``: BPFO ``N/2 f_r (1 - g)``, BPFI ``N/2 f_r (1 + g)`` (thesis 2.15),
    BSF ``D/(2d) f_r (1 - g^2)`` (once per ball spin; a spall touching both races shows at twice
    this), FTF ``f_r/2 (1 - g)``. ``contact_angle`` in rad; diameters in any common unit.

    Returns
    -------
    dict with ``bpfo_hz``, ``bpfi_hz``, ``bsf_hz``, ``ftf_hz``.
    """
    return _empt.bearing_frequencies(
        int(n_balls), float(ball_diameter), float(pitch_diameter), float(contact_angle), float(shaft_hz)
    )
