"""The kernel flux form's fluxes integrated by the trapezoidal rule under a damped generalized-α (docs/model.md
section 12.2).

In the kernel form (:func:`mbs_models.stage.attach_flux_form`) the six fluxes ψ are the velocities of an ODE2
node of mass 1, so Exudyn's generalized-α (Arnold and Brüls' form: the algorithmic acceleration a of
(1 − α_m) a₁ + α_m a₀ = (1 − α_f) ẍ₁ + α_f ẍ₀, and v₁ = v₀ + h ((1 − γ) a₀ + γ a₁)) would damp them with the
mechanics' ρ∞, while the separate form's ODE1 fluxes are integrated by the trapezoidal rule whatever ρ∞
(``benchmarks/flux_integration_schemes.py``). So the flux rows return, instead of the rate f = dψ/dt,

    g₁ = c (f₁ + f₀) + p_a a₀ + p_g g₀,   c = (1 − α_m) / (2 γ (1 − α_f)),
    p_a = (α_m − (1 − α_m)(1 − γ)/γ) / (1 − α_f),   p_g = −α_f / (1 − α_f),

the "acceleration" whose generalized-α update is ψ₁ = ψ₀ + h (f₀ + f₁)/2 exactly: the fluxes by the
trapezoidal rule, the mechanics damped by ρ∞. f₀ and g₀ are the previous step's, a₀ = [(f₋₁ + f₀)/2 −
(1 − γ) a₋₁]/γ the algorithmic acceleration that update gave; all three are taken from the last call of the
previous step (its accepted state: Exudyn calls the force function last at the converged iterate), noticed by
the time argument changing. At the start time the rate itself is returned (Exudyn's initial accelerations),
and a₀ = g₀ = f₀ = f(0). The Jacobian's flux rows are c times the rates'. The state lives in one float64
array (:func:`new_state`) that the generated kernel reads and writes.
"""
from __future__ import annotations

import numpy as np

# the state array: start time, time of the last call, started flag, c, p_a, p_g, γ, then f₀, g₀, a₀ and the last
# call's f and g (six each)
START, LAST, STARTED, C, PA, PG, GAMMA = range(7)
F0, G0, A0, LAST_F, LAST_G = (7 + 6 * k for k in range(5))
STATE_SIZE = LAST_G + 6


def generalized_alpha_parameters(spectral_radius: float) -> tuple[float, float, float]:
    """(α_m, α_f, γ) of Exudyn's generalized-α at ρ∞ (Chung and Hulbert's choice in Arnold and Brüls' form):
    α_m = (2ρ∞ − 1)/(ρ∞ + 1), α_f = ρ∞/(ρ∞ + 1), γ = 1/2 + α_f − α_m."""
    rho = float(spectral_radius)
    am, af = (2.0 * rho - 1.0) / (rho + 1.0), rho / (rho + 1.0)
    return am, af, 0.5 + af - am


def new_state(spectral_radius: float) -> np.ndarray:
    """A fresh state array for a run whose generalized-α has ρ∞ = ``spectral_radius`` (module docstring)."""
    from .validation import ParameterError
    if not 0.0 <= float(spectral_radius) <= 1.0:
        raise ParameterError("spectral_radius", spectral_radius, "must lie between 0 and 1")
    am, af, gamma = generalized_alpha_parameters(spectral_radius)
    state = np.zeros(STATE_SIZE)
    state[C] = (1.0 - am) / (2.0 * gamma * (1.0 - af))
    state[PA] = (am - (1.0 - am) * (1.0 - gamma) / gamma) / (1.0 - af)
    state[PG] = -af / (1.0 - af)
    state[GAMMA] = gamma
    return state


def emit_flux_rows(w, rates: list[str], state: str = "H") -> list[str]:
    """Write the code that turns the six rates (names or expressions, [V]) into the returned flux rows g
    (module docstring), keeping the step's history in the array ``state``; returns the six names of g."""
    s = state
    w(f"if {s}[{STARTED}] == 0.0:")
    w(f"{s}[{START}] = t", 2)
    w(f"{s}[{LAST}] = t", 2)
    w(f"{s}[{STARTED}] = 1.0", 2)
    w(f"if t != {s}[{LAST}]:")  # a new step: the last call held the previous step's accepted state
    w(f"if {s}[{LAST}] == {s}[{START}]:", 2)
    for k in range(6):
        w(f"{s}[{A0 + k}] = {s}[{LAST_F + k}]", 3)
    w("else:", 2)
    for k in range(6):
        w(f"{s}[{A0 + k}] = (0.5 * ({s}[{F0 + k}] + {s}[{LAST_F + k}]) - (1.0 - {s}[{GAMMA}]) * {s}[{A0 + k}])"
          f" / {s}[{GAMMA}]", 3)
    for k in range(6):
        w(f"{s}[{F0 + k}] = {s}[{LAST_F + k}]", 2)
        w(f"{s}[{G0 + k}] = {s}[{LAST_G + k}]", 2)
    w(f"{s}[{LAST}] = t", 2)
    names = [f"trg{k}" for k in range(6)]
    w(f"if t == {s}[{START}]:")
    for k in range(6):
        w(f"{names[k]} = {rates[k]}", 2)
    w("else:")
    for k in range(6):
        w(f"{names[k]} = {s}[{C}] * ({rates[k]} + {s}[{F0 + k}]) + {s}[{PA}] * {s}[{A0 + k}]"
          f" + {s}[{PG}] * {s}[{G0 + k}]", 2)
    for k in range(6):
        w(f"{s}[{LAST_F + k}] = {rates[k]}")
        w(f"{s}[{LAST_G + k}] = {names[k]}")
    return names


def emit_jacobian_scale(w, state: str = "H", name: str = "trs") -> str:
    """Write the factor of the Jacobian's flux rows (c; 1 at the start time); returns its name."""
    w(f"{name} = {state}[{C}]")
    w(f"if {state}[{STARTED}] != 0.0 and t == {state}[{START}]:")
    w(f"{name} = 1.0", 2)
    return name
