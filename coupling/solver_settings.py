"""Which form the flux equations take in a run, and the solver settings that go with it (docs/model.md
section 12). The choices were made on evidence: the largest line error against h = 1e-5 s over the loads,
a tooth fault and the fidelities (README, convergence table; ``benchmarks/integrator_study.py``).

* 'kernel' (:func:`mbs_models.stage.attach_flux_form`): the six fluxes are the velocities of an ODE2 node that
  the stage's mesh connector carries; one compiled call returns the mesh forces, T_em and dψ/dt, with a full
  analytic Jacobian; no pre-step. The integrator's numerical damping then also acts on ψ.
* 'separate': the flux equations as their own ODE1 block (the fast profile's 'matrix' form set once per step,
  or the reference profile's user function). Exudyn's GeneralizedAlpha integrates ODE1 coordinates by the
  trapezoidal rule whatever ρ∞ (measured: y' = λy and a forced one give the trapezoidal rule's numbers at ρ∞ 0.3
  and 1), so there ψ is undamped while the mechanics are damped; one ρ∞ cannot give the kernel form that.

'auto' takes the kernel form where it is proven within 0.2 dB of h = 1e-5 s in every case of the study: at
steps of 2e-5 s or finer (:data:`AUTO_KERNEL_MAX_STEP`), on both fidelities, and the separate form at the
default 4e-5 s.
"""
from __future__ import annotations

from .protocol import FLUX_EQUATIONS, RunProtocol  # noqa: F401  (the choices)
# the separate ODE1 form: ρ∞ 0.3 had the smallest largest line error over loads 0.25, 0.5, 1 and a fault
SEPARATE_SPECTRAL_RADIUS = 0.3
# the kernel form: ψ is an ODE2 velocity, damped by the integrator too. benchmarks/flux_form_study.py at 4e-5 s,
# largest line error against h = 1e-5 s over loads 0, 0.25, 0.5, 0.75, 1 and a tooth fault: ρ∞ 0.5 0.30 dB,
# 0.7 0.26 dB, 0.8 0.31, 0.9 0.33, 0.95 0.34, 1 0.34 (the separate form at 0.3: 0.18 dB); 0.7 has the smallest,
# but no ρ∞ keeps every load within 0.2 dB (3 f_m in T_em at 50 and 75 % load), so at 4e-5 s the kernel form
# is not 'auto''s choice. At 2e-5 s ρ∞ 0.7 again has the smallest largest error (0.064 dB; 0.3: 0.100, 1: the
# planar run diverged). At h = 1e-5 s both forms agree within 0.006 dB: the difference is the step.
KERNEL_SPECTRAL_RADIUS = 0.7
# the kernel form's full Jacobian converges in one Newton iteration; 1e-6 instead of 1e-4 changed no line
# by more than 0.001 dB (50 % load) for 5 % more iterations at 4e-5 s, and at 2e-5 s none (full and 25 % load,
# planar, GRC chain) for 1.03-1.99 iterations a step instead of 1.00-1.10
KERNEL_RELATIVE_TOLERANCE = 1e-4
# 'auto' takes the kernel form at every step for these fidelities: none, as at the default 4e-5 s no ρ∞ keeps
# every case within 0.2 dB (above)
AUTO_KERNEL_FIDELITIES: tuple[str, ...] = ()
# ... and at steps of this [s] or finer on every fidelity. benchmarks/flux_form_study.py, kernel form, ρ∞ 0.7,
# relative tolerance 1e-4, at 2e-5 s (the output decimated to 25 kHz): largest line error against h = 1e-5 s
# 0.064 dB over loads 0-1, the tooth fault, the planar fidelity and the GRC chain (ρ∞ 0.3: 0.100; ρ∞ 1: the planar
# run diverged; tolerance 1e-6: the same errors for up to twice the Newton iterations), and at 1e-5 s within
# 0.006 dB of the separate form; its whole process costs 0.6-0.7 times the separate form's at the same step.
# At the default step the separate form stays: the kernel form at 2e-5 s costs 1.0-1.3 times the separate form
# at 4e-5 s (README), not less.
AUTO_KERNEL_MAX_STEP = 2e-5


def flux_form_chosen(protocol: RunProtocol, fidelity: str) -> bool:
    """True when the run's fluxes go into the stage's kernel: ``protocol.flux_equations`` 'kernel', or 'auto'
    where the kernel form is proven (a step of :data:`AUTO_KERNEL_MAX_STEP` or finer, or a fidelity in
    :data:`AUTO_KERNEL_FIDELITIES`), with the fast profile and the implicit solver (the caller also needs the
    stage's kernels and the generator on the sun)."""
    choice = getattr(protocol, "flux_equations", "auto")
    if protocol.solver_profile != "fast" or protocol.solver != "generalized_alpha" or choice == "separate":
        return False
    # the relative margin: a step given as 1 / 50 kHz is 2e-5 s to rounding
    return (choice == "kernel" or fidelity in AUTO_KERNEL_FIDELITIES
            or protocol.step <= AUTO_KERNEL_MAX_STEP * (1.0 + 1e-9))


def spectral_radius(protocol: RunProtocol, kernel_form: bool) -> float:
    """GeneralizedAlpha's ρ∞: the protocol's, or the form's own when it gives none."""
    if protocol.spectral_radius is not None:
        return protocol.spectral_radius
    return KERNEL_SPECTRAL_RADIUS if kernel_form else SEPARATE_SPECTRAL_RADIUS


def flux_integration_state(protocol: RunProtocol):
    """The kernel form's flux state (:func:`mbs_models.flux_trapezoid.new_state`) for the run's ρ∞, so that its
    fluxes are integrated by the trapezoidal rule as the separate form's are, and only the mechanics are damped."""
    from mbs_models.flux_trapezoid import new_state
    return new_state(spectral_radius(protocol, kernel_form=True))
