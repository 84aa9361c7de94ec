"""Which form the flux equations take in a run, and the solver settings that go with it (docs/model.md
section 12). The choices were made on evidence: the largest line error against h = 1e-5 s over the loads,
a tooth fault, the fidelities and the GRC chain (README, "The fluxes inside the kernel";
``benchmarks/flux_form_study.py``, ``benchmarks/integrator_study.py``).

* 'kernel' (:func:`mbs_models.stage.attach_flux_form`): the six fluxes are the velocities of an ODE2 node that
  the stage's mesh connector carries; one compiled call returns the mesh forces, T_em and the flux rows, with
  a full analytic Jacobian; one Newton iteration a step, no pre-step. The flux rows are the rates turned so
  that the generalized-α update of ψ is the trapezoidal rule (:mod:`mbs_models.flux_trapezoid`, the run's
  :func:`flux_integration_state`): only the mechanics take the numerical damping of ρ∞.
* 'separate': the flux equations as their own ODE1 block (the fast profile's 'matrix' form set once per step,
  or the reference profile's user function), which Exudyn's GeneralizedAlpha integrates by the trapezoidal
  rule whatever ρ∞ (``benchmarks/flux_integration_schemes.py``).

'auto' takes the kernel form on both fidelities (:data:`AUTO_KERNEL_FIDELITIES`), where it is proven as close
to h = 1e-5 s as the separate form, at about half its cost.
"""
from __future__ import annotations

from .protocol import FLUX_EQUATIONS, RunProtocol  # noqa: F401  (the choices)
# the separate ODE1 form: ρ∞ 0.3 had the smallest largest line error over loads 0.25, 0.5, 1 and a fault
SEPARATE_SPECTRAL_RADIUS = 0.3
# the kernel form, ψ by the trapezoidal rule. benchmarks/flux_form_study.py at 4e-5 s, largest line error against
# h = 1e-5 s over loads 0.25, 0.5, 0.75, 1, a tooth fault and the planar fidelity (no load: lines at the floor):
# ρ∞ 0 0.18 dB, 0.15 0.15, 0.3 0.18, 0.5 0.35, 0.7 0.29 (the separate form at 0.3: 0.18); the GRC chain 1.02,
# 0.67, 0.62, 0.43, 0.22 (separate: 0.62), within 0.2 dB at no ρ∞ up to 0.7, nor in the separate form. 0.3 keeps
# every case within 0.012 dB of the separate form's line table (the chain 0.035) and the chain at its 0.62;
# 0.15 would gain 0.03 dB on the paper's cases and lose 0.05 on the chain. (With ψ as plain ODE2 velocities,
# damped too, no ρ∞ kept every case within 0.2 dB: 0.26 dB at best, at 0.7.)
KERNEL_SPECTRAL_RADIUS = 0.3
# the kernel form's full Jacobian converges in one Newton iteration. ψ by the trapezoidal rule, ρ∞ 0.3, 4e-5 s:
# 1e-6 instead of 1e-4 moved no largest error by more than 0.002 dB (full and 50 % load, planar, GRC chain) for
# 1.05-2.09 iterations a step instead of 1.00-1.37; 1e-3 by at most 0.010 dB (the chain) for 1.00-1.06, but the
# mean torque's offset from one iteration grows with it (3e-6 of it at 1e-4, 1e-11 at 1e-8), so 1e-4 stays
KERNEL_RELATIVE_TOLERANCE = 1e-4
# 'auto' takes the kernel form for these fidelities (at any step; the chains are torsional)
AUTO_KERNEL_FIDELITIES: tuple[str, ...] = ("torsional", "planar")


def flux_form_chosen(protocol: RunProtocol, fidelity: str) -> bool:
    """True when the run's fluxes go into the stage's kernel: ``protocol.flux_equations`` 'kernel', or 'auto'
    for a fidelity where the kernel form is proven (:data:`AUTO_KERNEL_FIDELITIES`), with the fast profile and
    the implicit solver (the caller also needs the stage's kernels; a generator behind a shaft gets a
    connector of its own)."""
    choice = getattr(protocol, "flux_equations", "auto")
    if protocol.solver_profile != "fast" or protocol.solver != "generalized_alpha" or choice == "separate":
        return False
    return choice == "kernel" or fidelity in AUTO_KERNEL_FIDELITIES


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


def _line_stage(line, stages: int) -> int | None:
    """The 0-based stage whose meshes excite ``line`` (a LineSpec): its group ``stage`` / ``stage_K`` or its name's
    ``sK.`` prefix; None for a line no stage declares (a drive's) in a chain."""
    import re
    if line.group == "stage" or stages == 1:
        return 0
    for text, pattern in ((line.group, r"^stage_(\d+)$"), (line.name, r"^s(\d+)\.")):
        match = re.match(pattern, text)
        if match and 1 <= int(match.group(1)) <= stages:
            return int(match.group(1)) - 1
    return None


def choose_run_step(params, protocol: RunProtocol, fidelity: str, drive=None):
    """(protocol, StepChoice or None): the protocol with the step the run takes, and the choice that gave it.

    With ``protocol.step_rule == 'accuracy'`` and the generalized-α solver, the step is ``protocol.step`` divided
    by the smallest whole number whose predicted line error (:func:`mbs_models.step_accuracy.choose_step`, the
    linearised gear train with the generator rotor at the run's load, ρ∞ of the run's flux form) is within
    :data:`mbs_models.step_accuracy.PREDICTED_ERROR_LIMIT_DB` on every line the run declares. Otherwise the
    protocol as given and None. The returned protocol's ``step_rule`` is 'fixed', so it is not chosen again."""
    import dataclasses

    from mbs_models.gearbox import as_chain
    from mbs_models.step_accuracy import choose_step, linear_gear_train
    from .drivetrain import drive_and_operating_point
    from .postprocess import line_specs
    from .rotor_circuits import RotorCircuitRun
    if protocol.step_rule != "accuracy" or protocol.solver != "generalized_alpha":
        return protocol, None
    chain = as_chain(params.gearbox)
    drive, point = drive_and_operating_point(params, protocol, drive, RotorCircuitRun(params))
    input_speed = point.generator.speed / chain.kinematic_ratio  # the start, as add_drivetrain builds it
    # the excitation ΔK q_static is linear in the torque, the predicted ratio not: any torque but 0 gives it
    torque = point.carrier_torque if point.carrier_torque != 0.0 else 1.0
    model = linear_gear_train(chain, params.generator.rotor_inertia, torque, fidelity)
    lines = [(line.name, line.frequency_hz, _line_stage(line, len(chain.stages)))
             for line in line_specs(params, None, input_speed, protocol.fault_lines, drive)]
    choice = choose_step(model, lines, protocol.step, spectral_radius(protocol, flux_form_chosen(protocol, fidelity)))
    return dataclasses.replace(protocol, step=choice.step, step_rule="fixed"), choice
