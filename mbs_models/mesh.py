"""Mesh laws of a planetary stage (plain numpy, no Exudyn): damping, stiffness, transmission error.

Equation numbers are the paper's (Daneshi-Far et al., ICEM 2012); SPEC.md section 3.
"""
from __future__ import annotations

import math


def mesh_damping_sun_planet(damping_ratio: float, mean_stiffness: float, inertia_sun: float,
                            inertia_planet: float, base_radius_sun: float, base_radius_planet: float) -> float:
    """Sun–planet mesh damping [N·s/m], eq. (18) with the mean stiffness:

    d_sp = 2 ζ sqrt( k̄ J_s J_p / (rb_s² J_p + rb_p² J_s) ),

    J_s being the sun's whole rotational inertia in the model (generator rotor included).
    """
    reduced = inertia_sun * inertia_planet / (base_radius_sun ** 2 * inertia_planet
                                              + base_radius_planet ** 2 * inertia_sun)
    return 2.0 * damping_ratio * math.sqrt(mean_stiffness * reduced)


def mesh_damping_ring_planet(damping_ratio: float, mean_stiffness: float, inertia_planet: float,
                             base_radius_planet: float) -> float:
    """Ring–planet mesh damping [N·s/m], eq. (19) with the mean stiffness: d_rp = 2 ζ sqrt(k̄ J_p / rb_p²)."""
    return 2.0 * damping_ratio * math.sqrt(mean_stiffness * inertia_planet / base_radius_planet ** 2)
