"""The stator supply: phase-to-neutral voltages of the grid (docs/model.md section 4).

Phase k (a, b, c = 0, 1, 2) of the fundamental:

    v_k(t) = V̂ · A_k · cos(ω t − k·2π/3 + φ_k)

with V̂ = V_LL·√2/√3 (326.6 V for 400 V), the per-unit amplitudes A_k and extra phases φ_k of
:class:`~electrical.parameters.GridParameters` (supply unbalance; balanced by default), and
for each :class:`~electrical.parameters.VoltageHarmonic` (order h, amplitude a_h per unit of
V̂, phase φ_h)

    + V̂ · a_h · cos(h (ω t − k·2π/3) + φ_h)

so that the 5th harmonic is negative and the 7th positive sequence, and triplen harmonics
are zero sequence. The voltages are applied between each stator terminal and the star
point, i.e. with the star point tied to the grid neutral.
"""
from __future__ import annotations

import cmath
import math
from typing import Callable

import numpy as np

from .parameters import GridParameters

TWO_PI_3 = 2.0 * math.pi / 3.0


def phase_voltages(grid: GridParameters, t, phases: int = 3) -> np.ndarray:
    """Stator phase voltages [V] at times ``t`` [s]: array of shape t.shape + (3,) for a, b, c (the first
    ``phases`` of them: 1 gives v_a alone, at a third of the cost)."""
    t = np.asarray(t, dtype=float)
    vpk, w = grid.phase_peak_voltage, grid.angular_frequency
    k = np.arange(phases)
    arg = w * t[..., None] - k * TWO_PI_3
    v = vpk * np.asarray(grid.phase_amplitudes[:phases]) * np.cos(arg + np.asarray(grid.phase_shifts[:phases]))
    for h in grid.harmonics:
        v = v + vpk * h.amplitude * np.cos(h.order * arg + h.phase)
    return v


def voltage_function(grid: GridParameters) -> Callable[[float], tuple[float, float, float]]:
    """A fast scalar evaluator ``v(t) -> (v_a, v_b, v_c)`` [V] for the user functions.

    Specialised on build: a balanced grid costs two cosines (v_c = −v_a − v_b); unbalance
    and harmonics add only their own terms. Uses ``math`` only, no numpy.
    """
    vpk, w = grid.phase_peak_voltage, grid.angular_frequency
    cos = math.cos
    amps = [vpk * a for a in grid.phase_amplitudes]
    phases = [-k * TWO_PI_3 + grid.phase_shifts[k] for k in range(3)]
    harmonics = tuple((float(h.order), vpk * h.amplitude, h.phase) for h in grid.harmonics if h.amplitude != 0.0)

    if grid.is_balanced:
        shift = TWO_PI_3

        def balanced(t: float) -> tuple[float, float, float]:
            x = w * t
            va, vb = vpk * cos(x), vpk * cos(x - shift)
            return va, vb, -va - vb
        return balanced

    a0, a1, a2 = amps
    p0, p1, p2 = phases

    def general(t: float) -> tuple[float, float, float]:
        x = w * t
        va, vb, vc = a0 * cos(x + p0), a1 * cos(x + p1), a2 * cos(x + p2)
        for order, amp, ph in harmonics:
            y = order * x + ph
            d = order * TWO_PI_3
            va += amp * cos(y)
            vb += amp * cos(y - d)
            vc += amp * cos(y - 2.0 * d)
        return va, vb, vc
    return general


def positive_sequence_phasor(grid: GridParameters) -> complex:
    """Peak phasor of the positive-sequence fundamental, referred to phase a [V].

    V₁ = (1/3) Σ_k V̂ A_k e^{jφ_k} (the phase-k phasor V̂ A_k e^{j(φ_k − k 2π/3)} turned back by
    k·2π/3). It equals V̂ for a balanced grid. The steady-state equivalent circuit uses it.
    """
    vpk = grid.phase_peak_voltage
    return sum(vpk * a * cmath.exp(1j * p) for a, p in zip(grid.phase_amplitudes, grid.phase_shifts)) / 3.0
