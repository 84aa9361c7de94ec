"""Kinematics of a planetary stage with fixed ring (plain numpy, no Exudyn).

Angles and speeds are absolute and positive in the carrier's drive direction
(SPEC.md section 3). Zero mesh deflection gives the relations used here,
which follow the base radii (the tooth counts only count mesh cycles).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .parameters import GearboxParameters


def carrier_speed_from_sun(gearbox: GearboxParameters, sun_speed: float) -> float:
    """ω_c = ω_s / (1 + rb_r/rb_s) [rad/s] at zero deflection."""
    return sun_speed * gearbox.sun.base_radius / (gearbox.sun.base_radius + gearbox.ring.base_radius)


def planet_speed_absolute(gearbox: GearboxParameters, carrier_speed: float) -> float:
    """Absolute planet speed ω_p = ω_c (1 − rb_r/rb_p) [rad/s]: negative, opposite to the carrier."""
    return carrier_speed * (1.0 - gearbox.ring.base_radius / gearbox.planet.base_radius)


def mesh_frequency(gearbox: GearboxParameters, carrier_speed: float) -> float:
    """Mesh frequency f_m = Z_r f_c [Hz] (eq. (25): Z_s Z_r/(Z_s + Z_r) f_sg at zero deflection)."""
    return gearbox.ring.teeth * carrier_speed / (2.0 * math.pi)


@dataclass(frozen=True)
class CharacteristicFrequencies:
    """Gearbox frequencies of eq. (25) [Hz] at one operating point."""

    f_sg: float  # sun (output shaft) rotation
    f_p: float  # planet rotation, absolute, as a positive frequency
    f_c: float  # carrier rotation
    f_m: float  # mesh


def characteristic_frequencies(gearbox: GearboxParameters, sun_speed: float,
                               carrier_speed: float | None = None,
                               planet_speed: float | None = None) -> CharacteristicFrequencies:
    """Eq. (25) from measured mean speeds [rad/s]; speeds not given follow from the sun's by kinematics.

    f_sg = ω_s/2π, f_p = |ω_p|/2π, f_m = Z_r ω_c / 2π.
    """
    if carrier_speed is None:
        carrier_speed = carrier_speed_from_sun(gearbox, sun_speed)
    if planet_speed is None:
        planet_speed = planet_speed_absolute(gearbox, carrier_speed)
    two_pi = 2.0 * math.pi
    return CharacteristicFrequencies(
        f_sg=abs(sun_speed) / two_pi,
        f_p=abs(planet_speed) / two_pi,
        f_c=abs(carrier_speed) / two_pi,
        f_m=mesh_frequency(gearbox, abs(carrier_speed)),
    )
