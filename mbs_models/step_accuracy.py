"""How much a fixed-step generalized-α run changes a line, predicted from the linearised gear train (docs/model.md
section 6.3, "The step rule"), and the largest step that keeps the prediction within a limit.

Exudyn's generalized-α (Arnold and Brüls 2007: equilibrium at t_{n+1}, an acceleration-like variable a) applied
to M q̈ + D q̇ + K q = F e^{iΩt} has the steady discrete solution q_n = X z^n, z = e^{iΩh}, with

    X = (K + s_v D + s_a M)⁻¹ F,

the continuous solution's (K + iΩ D − Ω² M)⁻¹ F with iΩ and −Ω² replaced by the factors of
:func:`generalized_alpha_factors`. The ratio of the two responses of the generator rotor at a line frequency is
the integrator's error on that line for the linear part of the model. It is largest where a lightly damped mode
lies near a line (the GRC gearbox's helical pair mode at 3.8 kHz against its 2.07 kHz 3 f_m), and small where
the modes lie far above the lines (the paper's planet modes at 9.8 and 45 kHz against 1.79 kHz).

The parametric excitation, the generator's fluxes and the mixing of the stiffness harmonics add errors this
linear picture does not hold; measured against h = 1e-5 s runs (README, "Step and sampling rate") the largest line
error was 1.3 to 2.3 times the prediction where the prediction was 0.07 dB or more (the GRC chain at 2e-5 and 4e-5 s).
So the limit on the prediction, :data:`PREDICTED_ERROR_LIMIT_DB`, is half the 0.2 dB asked of a line table.
"""
from __future__ import annotations

import cmath
import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .validation import ParameterError, PlausibilityWarning, quantity, require_positive

# The largest predicted line error [dB] a chosen step may have: half the 0.2 dB a line table may differ from
# h = 1e-5 s, because the measured errors were up to 2.3 times the linear prediction (module text).
PREDICTED_ERROR_LIMIT_DB = 0.1
# The step is divided by 1, 2, ..., this many at most: each divisor keeps the step a divisor of the output
# sampling period and of a converter's control period.
MAX_STEP_DIVISOR = 8
# The relative change of the mesh stiffness that gives a stage's excitation pattern ΔK q_static.
_STIFFNESS_PERTURBATION = 0.01


def generalized_alpha_factors(omega: float, step: float, spectral_radius: float) -> tuple[complex, complex]:
    """(s_v, s_a): what iΩ and −Ω² become [1/s, 1/s²] in the steady response of Exudyn's generalized-α at
    step h [s] to a forcing at Ω [rad/s], for the spectral radius ρ∞ [-].

    With α_m = (2ρ∞ − 1)/(ρ∞ + 1), α_f = ρ∞/(ρ∞ + 1), γ = 1/2 + α_f − α_m, β = (γ + 1/2)²/4, z = e^{iΩh}:
    c_v = 1 − γ + γ z, c_x = 1/2 − β + β z, r = ((1 − α_m) z + α_m)/((1 − α_f) z + α_f), and

        s_v = c_v (z − 1) / (h (c_v + c_x (z − 1))),   s_a = r (z − 1)² / (h² (c_v + c_x (z − 1))),

    from q_{n+1} = q_n + h v_n + h²((1/2 − β) a_n + β a_{n+1}), v_{n+1} = v_n + h((1 − γ) a_n + γ a_{n+1}),
    (1 − α_m) a_{n+1} + α_m a_n = (1 − α_f) q̈_{n+1} + α_f q̈_n and the equilibrium at t_{n+1}. Both tend to
    iΩ and −Ω² as Ωh → 0 (second order)."""
    rho = float(spectral_radius)
    if not 0.0 <= rho <= 1.0:
        raise ParameterError("spectral_radius", rho, "must be in [0, 1]")
    h = require_positive("step", step, "s")
    a_m, a_f = (2.0 * rho - 1.0) / (rho + 1.0), rho / (rho + 1.0)
    gamma = 0.5 + a_f - a_m
    beta = 0.25 * (gamma + 0.5) ** 2
    z = cmath.exp(1j * omega * h)
    c_v = 1.0 - gamma + gamma * z
    c_x = 0.5 - beta + beta * z
    ratio = ((1.0 - a_m) * z + a_m) / ((1.0 - a_f) * z + a_f)
    den = h * (c_v + c_x * (z - 1.0))
    return c_v * (z - 1.0) / den, ratio * (z - 1.0) ** 2 / (h * den)


@dataclass(frozen=True)
class LinearGearTrain:
    """The gear train linearised at its static load with every mesh at its mean stiffness, in the coordinates
    left free by its constraints: mass M, damping D, stiffness K (n × n), the generator rotor's row ``output``
    (n,), and per stage its mesh excitation pattern ``excitations[k]`` (n,): ΔK_k q_static, the generalized forces
    of a small in-phase change of stage k's mesh stiffness at the static deflection (the mesh-frequency forcing)."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    output: np.ndarray
    excitations: tuple[np.ndarray, ...]
    natural_frequencies_hz: tuple[float, ...]

    def line_error_db(self, frequency_hz: float, step: float, spectral_radius: float,
                      stage: int | None = None) -> float:
        """20 log10 |X_d/X_c| [dB]: the generator rotor's response at ``frequency_hz`` [Hz] under generalized-α at
        ``step`` [s] against the exact response, for the excitation of ``stage`` (0-based; None: all stages'
        together, for a line no stage declares). A line is excited by its own stage: another stage's excitation
        can put an antiresonance of the rotor's response on it, where a relative error means nothing."""
        omega = 2.0 * math.pi * float(frequency_hz)
        s_v, s_a = generalized_alpha_factors(omega, step, spectral_radius)
        force = sum(self.excitations) if stage is None else self.excitations[stage]
        exact = self.output @ np.linalg.solve(self.stiffness + 1j * omega * self.damping - omega ** 2 * self.mass,
                                              force)
        if abs(exact) == 0.0:
            return 0.0
        discrete = self.output @ np.linalg.solve(self.stiffness + s_v * self.damping + s_a * self.mass, force)
        return 20.0 * math.log10(abs(discrete) / abs(exact))


def _null_space(constraints: np.ndarray, size: int) -> np.ndarray:
    """An orthonormal basis [n × (n − rank)] of the null space of the constraint Jacobian (numpy's SVD)."""
    if constraints.shape[0] == 0:
        return np.eye(size)
    _, sv, vt = np.linalg.svd(constraints)
    rank = int(np.sum(sv > 1e-10 * max(1.0, float(sv.max(initial=0.0)))))
    return vt[rank:].T


def linear_gear_train(chain, generator_inertia: float, input_torque: float, fidelity: str = "torsional"
                      ) -> LinearGearTrain:
    """The :class:`LinearGearTrain` of ``chain`` (a GearboxChain or one stage's GearboxParameters) with the generator
    rotor of ``generator_inertia`` [kg·m²], loaded by ``input_torque`` [N·m] on the first stage's input
    (:func:`mbs_models.gearbox.linearised_chain`, with damping). Each stage's excitation is the change of the
    system's stiffness when that stage's meshes are 1 % stiffer (the stage's ``scaled_mesh_stiffness``), applied
    to the static deflection."""
    from .gearbox import as_chain, linearised_chain, model_of
    chain = as_chain(chain)
    require_positive("generator_inertia", generator_inertia, "kg m^2")
    base = linearised_chain(chain, fidelity, generator_inertia=generator_inertia, input_torque=input_torque,
                            damping=True)
    basis = _null_space(base.constraints, base.mass.shape[0])
    excitations = []
    for k, stage in enumerate(chain.stages):
        stiffer = list(chain.stages)
        stiffer[k] = model_of(stage).scaled_mesh_stiffness(1.0 + _STIFFNESS_PERTURBATION)
        k_stiffer = linearised_chain(dataclasses.replace(chain, stages=tuple(stiffer)), fidelity,
                                     generator_inertia=generator_inertia, input_torque=input_torque).stiffness
        excitations.append(basis.T @ ((k_stiffer - base.stiffness) @ base.static_coordinates)
                           / _STIFFNESS_PERTURBATION)
    m_r, d_r, k_r = (basis.T @ x @ basis for x in (base.mass, base.damping, base.stiffness))
    values = np.linalg.eigvals(np.linalg.solve(m_r, k_r))
    freqs = tuple(sorted(math.sqrt(abs(v.real)) / (2.0 * math.pi) for v in values))
    return LinearGearTrain(m_r, d_r, k_r, basis[base.rotor_coordinate], tuple(excitations), freqs)


@dataclass(frozen=True)
class StepChoice:
    """The step a run takes: ``step`` [s] = ``largest_step`` / ``divisor``; ``errors_db`` the predicted error of
    each line (name → dB) at that step, ``largest_step_errors_db`` at the largest step; ``limit_db`` the limit."""

    step: float
    largest_step: float
    divisor: int
    errors_db: dict[str, float]
    largest_step_errors_db: dict[str, float]
    limit_db: float
    spectral_radius: float
    within_limit: bool = True

    @property
    def worst_line(self) -> tuple[str, float]:
        """(name, dB) of the line with the largest predicted error at the chosen step."""
        if not self.errors_db:
            return "", 0.0
        name = max(self.errors_db, key=lambda n: abs(self.errors_db[n]))
        return name, self.errors_db[name]

    def as_dict(self) -> dict:
        name, error = self.worst_line
        return {"step_s": self.step, "largest_step_s": self.largest_step, "divisor": self.divisor,
                "limit_db": self.limit_db, "within_limit": self.within_limit, "spectral_radius": self.spectral_radius,
                "worst_line": name, "worst_predicted_error_db": error,
                "predicted_error_db": dict(self.errors_db),
                "predicted_error_at_largest_step_db": dict(self.largest_step_errors_db)}


class StepAccuracyWarning(PlausibilityWarning):
    """Even the finest step the rule tries leaves a predicted line error above its limit (a mode on a line)."""


def choose_step(model: LinearGearTrain, lines: Sequence[tuple[str, float, int | None]], largest_step: float,
                spectral_radius: float, limit_db: float = PREDICTED_ERROR_LIMIT_DB,
                max_divisor: int = MAX_STEP_DIVISOR) -> StepChoice:
    """The largest step h = ``largest_step``/n [s], n = 1 … ``max_divisor``, whose predicted error
    (:meth:`LinearGearTrain.line_error_db`) on every line (name, frequency [Hz], its stage: 0-based or None) is
    at most ``limit_db`` [dB]. When no n reaches the limit (a lightly damped mode on a line, e.g. in a sweep
    through a resonance), the finest step is taken and a :class:`StepAccuracyWarning` names the line, its
    predicted error and the modes; ``within_limit`` of the choice is then False."""
    h_max = require_positive("step", largest_step, "s")
    require_positive("limit_db", limit_db, "dB")

    def errors(h):
        return {name: model.line_error_db(f, h, spectral_radius, stage) for name, f, stage in lines if f > 0.0}

    first = errors(h_max)
    found = first
    for n in range(1, int(max_divisor) + 1):
        found = first if n == 1 else errors(h_max / n)
        if all(abs(e) <= limit_db for e in found.values()):
            return StepChoice(h_max / n, h_max, n, found, first, limit_db, spectral_radius)
    name = max(found, key=lambda k: abs(found[k]))
    modes = ", ".join(f"{f:.0f}" for f in model.natural_frequencies_hz if f > 0)
    warnings.warn(StepAccuracyWarning(
        f"step = {quantity(h_max / max_divisor, 's')} (1/{max_divisor} of {quantity(h_max, 's')}) still leaves a "
        f"predicted error of {found[name]:+.2f} dB on the line {name} (limit {limit_db:g} dB): a mode lies on it "
        f"(natural frequencies {modes} Hz); give a smaller --step for that line to be right"), stacklevel=2)
    return StepChoice(h_max / max_divisor, h_max, max_divisor, found, first, limit_db, spectral_radius,
                      within_limit=False)
