"""One drive-train run, visual-free: build, solve, post-process, analyse (docs/model.md section 6).

Every gearbox takes the same path (the paper's single stage is a chain of one): :func:`coupling.drivetrain.add_drivetrain`
builds it, :func:`_solve` integrates it, :func:`coupling.postprocess.post_process` turns the recorded states into
series, spectra and the line table, and :func:`coupling.diagnosis.diagnose` explains a failure. The solver records
the bodies' angles and speeds and the six fluxes at every step (C++ sensors, no Python per sample).
"""
from __future__ import annotations

import dataclasses
import sys
import math
import re
import time as wallclock
from typing import Callable, TextIO

import exudyn as exu
import numpy as np

from mbs_models.gearbox import as_chain, model_of
from mbs_models.kinematics import FIDELITIES, absolute_angle_newton_tolerance
from mbs_models.planar import planar_linear_solver
from mbs_models.stage_planetary import load_sharing  # noqa: F401  (part of this module's API)
from mbs_models.validation import ParameterError, require_choice
from mbs_models.waveforms import JUMPING

from . import interrupt, solver_settings
from .diagnosis import RK44_STABILITY, RunDiverged, diagnose  # noqa: F401
from .drivetrain import Drive, DrivetrainItems, add_drivetrain, mesh_waveform
from .generator import initialize_flux_rates
from .parameters import DrivetrainParameters
from .preflight import check_run
from .postprocess import (_unit_of, highest_line_hz, line_specs, mark_crowded_lines, post_process,  # noqa: F401
                          provenance, spectra_of)
from .protocol import RunProtocol, check_run_memory
from .results import RunResult, line_record
from .run_checks import check_steady_start

from . import __version__  # noqa: F401  (one source: pyproject.toml, coupling/__init__.py)

# keys of ``gearsig run --json`` that a wind rotor's run adds (speed_spread_percent: every run)
WIND_SUMMARY_KEYS = ("mean_wind_mps", "mean_rotor_speed_rpm", "tip_speed_ratio", "power_coefficient",
                     "speed_spread_percent")


class Progress:
    """Simulated time, percent and time left on a stream, at most about twice a second.

    The time left comes from this machine's own speed in this run: the simulated time the solver has
    advanced since its first step divided by the wall time that took, measured over at least
    :attr:`CALIBRATION_S` of stepping (before, the display says it is measuring). Building the model and
    compiling kernels happen before the first step and do not enter the rate."""

    CALIBRATION_S = 1.0  # wall time of stepping [s] before the first estimate

    def __init__(self, total_time: float, stream: TextIO | None = None, label: str = "run"):
        # sys.stderr looked up now, not at import (a replaced stderr, as under pytest, must be the one used)
        self.total, self.stream, self.label = total_time, stream if stream is not None else sys.stderr, label
        self.start = wallclock.perf_counter()
        self.next_print = self.start + 0.5
        self.first: tuple[float, float] | None = None  # (wall, simulated time) at the first call from the solver

    def seconds_left(self, t: float, now: float) -> float | None:
        """Wall time left [s] at simulated time ``t`` and wall clock ``now``, from the rate measured since the
        first step; None until :attr:`CALIBRATION_S` of stepping has been measured."""
        if self.first is None:
            return None
        wall, simulated = now - self.first[0], t - self.first[1]
        if wall < self.CALIBRATION_S or simulated <= 0.0:
            return None
        return max(0.0, self.total - t) * wall / simulated

    def __call__(self, mbs, t: float) -> bool:
        now = wallclock.perf_counter()
        if self.first is None:
            self.first = (now, t)
        if now >= self.next_print:
            self.next_print = now + 0.5
            fraction = min(1.0, t / self.total) if self.total > 0 else 1.0
            left = self.seconds_left(t, now)
            estimate = "measuring this machine's speed" if left is None else f"about {left:5.0f} s left"
            self.stream.write(f"\r{self.label}: t = {t:7.3f} s of {self.total:.3f} s ({100 * fraction:5.1f} %), "
                              f"{estimate} ")
            self.stream.flush()
        return True

    def close(self):
        self.stream.write("\n")
        self.stream.flush()


class _Watchdog:
    """Pre-step function: every ``every`` steps it checks that the sun's speed and the fluxes are finite
    and stops the solver at once if not (so a diverged run ends where it diverged), and forwards to the
    progress display. ``function`` is what to hand to ``SetPreStepUserFunction``: a closure that calls the
    model's per-step work (``every_step``) and counts, with no attribute look-ups on the steps between checks."""

    def __init__(self, sun_node: int, flux_node: int, progress=None, every: int = 200, every_step=None):
        self.sun_node, self.flux_node, self.progress, self.every = sun_node, flux_node, progress, every
        self.every_step = every_step    # f(mbs, t) that the model needs before each step (or None)
        self.failed_at: float | None = None
        self.function = self._closure()

    def check(self, mbs, t: float) -> bool:
        # a Node1D gives a float, a planar NodeRigidBody2D (x, y, θ) an array: check every coordinate
        speed = np.ravel(mbs.GetNodeOutput(self.sun_node, exu.OutputVariableType.Coordinates_t))
        flux = mbs.GetNodeOutput(self.flux_node, exu.OutputVariableType.Coordinates)[0]
        if not (np.all(np.isfinite(speed)) and math.isfinite(flux)):
            self.failed_at = t
            return False
        if self.progress is not None:
            self.progress(mbs, t)
        return True

    def check_now(self, mbs, t: float) -> bool:
        """The check without the step counter (for a caller that counts itself, the kernel form's force
        function): False on an interrupt request or a non-finite state."""
        if interrupt.requested():
            return False
        return self.check(mbs, t)

    def _closure(self):
        every_step, every, check = self.every_step, self.every, self.check
        counter = [every]

        def pre_step(mbs, t: float) -> bool:
            if every_step is not None:
                every_step(mbs, t)
            counter[0] -= 1
            if counter[0]:
                return True
            counter[0] = every
            if interrupt.requested():  # SIGINT/SIGTERM: stop the solver; run_drivetrain raises RunInterrupted
                return False
            return check(mbs, t)
        return pre_step

    def __call__(self, mbs, t: float) -> bool:
        return self.function(mbs, t)


def refuse_jumping_waveform(params: DrivetrainParameters, protocol: RunProtocol) -> None:
    """Refuse the exact rectangular stiffness wave with the implicit solver, before anything is built.

    Its jumps make the residual discontinuous: when a step ends just past a jump, Newton's iterates
    oscillate across it and the step fails. Measured on examples/standard_30_15_60.toml: at the default
    4e-5 s the run stopped at 0.876 s with the ring-planet phase 2e-6 cycles past a jump (25 iterations,
    contractivity 1.7), at 2e-5 s already at 0.077 s; a smaller step only makes the landings more frequent.
    The explicit RK44 solver has no Newton iteration and carries the jumps (at its small stable step, see
    :data:`coupling.diagnosis.RK44_STABILITY`)."""
    if protocol.solver != "generalized_alpha" or mesh_waveform(params, protocol) == "constant":
        return
    chain = as_chain(params.gearbox)
    for k, stage in enumerate(chain.stages, start=1):
        mesh = model_of(stage).mesh_settings
        if mesh.waveform in JUMPING:
            where = "gearbox.mesh.waveform" if len(chain.stages) == 1 else f"gearbox.stages[{k - 1}].mesh.waveform"
            raise ParameterError(
                where, "rectangular",
                "the exact rectangular wave jumps between single and double contact, and the implicit solver's "
                "Newton iteration does not converge when a step ends at a jump (the run would stop at a random "
                "time); use waveform = 'smoothed' (the rectangle with edges over mesh.smoothing cycles; "
                "smoothing = 0.1 runs at the default step) or 'fourier' (mesh.harmonics terms), "
                "or --stiffness constant")


def simulation_settings(protocol: RunProtocol, jacobian_per_step: bool = False,
                        newton_tolerance: float | None = None, kernel_form: bool = False) -> exu.SimulationSettings:
    """Fixed-step, file-free, silent settings for a drive-train run.

    Newton's absolute tolerance is raised from the 1e-10 default (docs/model.md section 6.2: the mesh forces from
    absolute angles have a rounding floor near 1e-5 N) and automatic step reduction is off: a step that
    does not converge stops the run with its time instead of silently changing the sampling.
    """
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = protocol.step
    ss.timeIntegration.endTime = protocol.total_time
    ss.timeIntegration.numberOfSteps = protocol.number_of_steps
    ss.timeIntegration.verboseMode = 0
    ss.timeIntegration.stepInformation = 0
    ss.timeIntegration.adaptiveStep = False
    ss.timeIntegration.newton.absoluteTolerance = (protocol.newton_tolerance if newton_tolerance is None
                                                   else newton_tolerance)
    ss.timeIntegration.generalizedAlpha.spectralRadius = solver_settings.spectral_radius(protocol, kernel_form)
    if kernel_form:
        # the fluxes inside the kernel with a full analytic Jacobian: one Newton iteration a step reaches
        # a relative residual of about 1e-5 (coupling.solver_settings)
        ss.timeIntegration.newton.relativeTolerance = solver_settings.KERNEL_RELATIVE_TOLERANCE
    if jacobian_per_step:
        # The mesh stiffness changes within a few steps (10 harmonics of f_m), so a reused Jacobian goes
        # stale and modified Newton needs 4 to 6 iterations per step; with the connector's analytic
        # Jacobian a fresh one each step costs less than those iterations and converges in two. Measured
        # (1 s, 4e-5 s): per step 1.53 s; Jacobian on contractivity 0.5/0.2/0.05: 2.24/2.01/1.95 s; full
        # Newton 2.51 s.
        ss.timeIntegration.newton.modifiedNewtonJacUpdatePerStep = True
    ss.show.statistics = False
    return ss


def _solver_type(protocol: RunProtocol):
    return {"generalized_alpha": exu.DynamicSolverType.GeneralizedAlpha,
            "rk44": exu.DynamicSolverType.RK44}[protocol.solver]


def _solver_reason(error: BaseException) -> str:
    """The informative line of an Exudyn solver exception (it wraps user-function errors in prose)."""
    lines = [l.strip() for l in str(error).splitlines() if l.strip()]
    for line in lines:
        if re.match(r"^[A-Za-z_]*(Error|Exception): ", line) and not line.startswith("ModelError"):
            return line
    for line in lines:
        if "Newton" in line or "converge" in line:
            return line
    return type(error).__name__ + (f": {lines[0]}" if lines else "")


def _newton_tolerance(protocol: RunProtocol, items: DrivetrainItems, mbs) -> float:
    """The protocol's tolerance for the formulation that was built: stages without a reference motion
    (absolute angles: the planar fidelity) take, unless one is given, 1e-4 or, for long runs, a tolerance
    above the rounding floor of the angles they reach (:func:`mbs_models.kinematics.absolute_angle_newton_tolerance`
    at each such stage's fastest start speed times the run's time; ``mbs`` gives those speeds)."""
    absolute = [st for st in items.gearbox.stages if not st.reference_speeds]
    if protocol.newton_absolute_tolerance is None and protocol.reference_motion and absolute:
        return max(absolute_angle_newton_tolerance(st.law, _largest_angle(mbs, st, protocol.total_time))
                   for st in absolute)
    return protocol.newton_tolerance


def _largest_angle(mbs, stage_items, total_time: float) -> float:
    """The largest absolute angle [rad] a member of a stage reaches: its start angle plus its start speed
    times the run's time, the largest over the stage's nodes (a 2D node's rotation is its last coordinate)."""
    nodes = getattr(stage_items, "coordinate_nodes", None) or (stage_items.node_input, stage_items.node_output)
    largest = 0.0
    for node in nodes:
        angle = float(np.ravel(mbs.GetNodeParameter(node, "initialCoordinates"))[-1])
        speed = float(np.ravel(mbs.GetNodeParameter(node, "initialVelocities"))[-1])
        largest = max(largest, abs(angle) + abs(speed) * total_time)
    return largest


def run_drivetrain(params: DrivetrainParameters, protocol: RunProtocol | None = None, drive: Drive | None = None,
                   progress: Callable[[exu.MainSystem, float], bool] | None = None,
                   fidelity: str | None = None, mesh_stiffness=None, mesh_modifiers: dict | None = None,
                   reduce_rigid_supports: bool = True) -> RunResult:
    """Run the drive train under ``protocol`` and return its :class:`RunResult` (series, lines, metadata).

    fidelity : 'torsional' or 'planar'; None (default) = ``params.fidelity``. On the fast profile the planar
        stages take their generated force kernels with the analytic Jacobian and the 'matrix' flux equations
        (the reference-motion formulation is torsional only), and add their elastic bearings' forces and
        deflections to the series (``F_bearing_<member>_x``, ...).
    mesh_stiffness, mesh_modifiers : a user's mesh stiffness law and fault modifiers
        (:func:`coupling.drivetrain.add_drivetrain`); the post-processing reports the law that ran.
    reduce_rigid_supports : a planar run whose supports are all rigid runs in minimal coordinates (the same
        model, :func:`mbs_models.planar.planar_model`; its metadata's ``planar_model`` says how it was built);
        False keeps the translations with the rigid supports as constraints.

    Raises ParameterError for bad input (before anything is built) and :class:`RunDiverged` when the
    solver fails or the state turns non-finite; nothing is written by this function.
    """
    protocol = protocol or RunProtocol()
    fidelity = params.fidelity if fidelity is None else require_choice("fidelity", fidelity, FIDELITIES)
    if fidelity != params.fidelity:  # the result's parameters_toml must reproduce the run
        params = dataclasses.replace(params, fidelity=fidelity)
    # the step the run takes: the largest given one, divided until the predicted line error is small enough
    protocol, step_choice = solver_settings.choose_run_step(params, protocol, fidelity, drive)
    check_run_memory(params, protocol)  # before anything is built: the whole run is kept in memory
    wall_start = wallclock.perf_counter()
    # every check before the build, in one place (what sweep --dry-run makes too)
    check_run(params, protocol, drive, fidelity)
    mbs = exu.SystemContainer().AddSystem()
    items = add_drivetrain(mbs, params, protocol, drive=drive, fidelity=fidelity, mesh_stiffness=mesh_stiffness,
                           mesh_modifiers=mesh_modifiers, reduce_rigid_supports=reduce_rigid_supports)
    _check_faults_in_law(params, items)
    watchdog = _Watchdog(items.rotor_node, items.generator.flux_node, progress, every_step=items.pre_step)
    # The planar stages update their Jacobian every step: measured on the paper's
    # case with 1e12 N/m bearings (settle 0.2 s, record 0.4 s), modified Newton reusing a Jacobian over
    # steps left a broadband floor near -85 dB re 26 N m in T_em (the torsional run's lines lie near
    # -160 dB), whatever the tolerances; with a Jacobian per step the lines equal the torsional run's
    # within 0.01 dB (two Newton iterations per step, ~0.8 ms per step).
    statistics = _solve(mbs, protocol, items, watchdog,
                        lambda detail: diagnose(mbs, items, detail, params, protocol),
                        jacobian_per_step=items.jacobian_per_step or _built_planar(items),
                        newton_tolerance=_newton_tolerance(protocol, items, mbs))
    # the mesh laws: a kernel backend or 'none', the first stage's (the paper's one stage)
    statistics["kernels"] = items.gearbox.models[0].kernel_backend(items.stage)
    # how the connectors' user functions ran (C++ called by Exudyn directly, C builtins, Python) and why not faster
    from mbs_models.kernel_native import user_function_tiers
    statistics.update(user_function_tiers(mbs))
    result = post_process(mbs, params, protocol, items)
    check_steady_start(params, result.metadata)  # a start that was no steady state gives a transient: refused
    result.metadata["solver_statistics"] = statistics
    result.metadata["step_choice"] = (step_choice.as_dict() if step_choice is not None
                                      else {"step_s": protocol.step, "rule": "fixed"})
    result.metadata["wall_s"] = wallclock.perf_counter() - wall_start
    return result


def _built_planar(items) -> bool:
    """Whether the run's stages carry translation coordinates (a planar run not reduced to the rotations)."""
    return items.planar_model is not None and items.planar_model["model"] == "planar"


def _check_faults_in_law(params: DrivetrainParameters, items: DrivetrainItems) -> None:
    """Refuse to run faults that a stage's mesh law does not carry (never a healthy run labelled faulty)."""
    from mbs_models.faults import fault_stage
    gearbox = items.gearbox
    for number in sorted({fault_stage(f) for f in params.faults}):
        if gearbox.models[number - 1].law_is_healthy(gearbox.stages[number - 1]):
            raise ParameterError("faults", [type(f).KIND for f in params.faults if fault_stage(f) == number],
                                 f"stage {number}'s mesh law does not carry the fault modifiers (this build's "
                                 f"mesh law does not apply them)")


def chain_line_specs(params: DrivetrainParameters, measured: list[dict[str, float]] | None = None,
                     input_speed: float | None = None, fault_lines: str = "auto"):
    """The stages' and faults' lines of a run (:func:`coupling.postprocess.line_specs` without a drive)."""
    return line_specs(params, measured, input_speed, fault_lines)


def _solve(mbs, protocol: RunProtocol, items, watchdog, diagnose, jacobian_per_step: bool,
           newton_tolerance: float) -> dict:
    """Assemble, solve at a fixed step and return the solver statistics; the one solve of every run (a single
    stage or a chain). Raises ``diagnose(detail)`` (a RunDiverged) when the solver fails or the state turns
    non-finite, and RunInterrupted on SIGINT/SIGTERM."""
    hook = getattr(items.generator, "step_hook", None)
    if hook is not None and watchdog.every_step is None:  # the kernel form: the kernel calls the watchdog
        hook[0] = watchdog.check_now
    else:
        mbs.SetPreStepUserFunction(watchdog.function)
    mbs.Assemble()
    initialize_flux_rates(mbs, items.generator)
    ss = simulation_settings(protocol, jacobian_per_step=jacobian_per_step, newton_tolerance=newton_tolerance,
                             kernel_form=items.generator.flux_equations == "kernel")
    if protocol.solver_profile == "fast" and any(st.fidelity == "planar" for st in items.gearbox.stages):
        planar_linear_solver(ss)  # the LU, not the inverse: the planar system is about three times larger
    solve_start = wallclock.perf_counter()
    # Exudyn prints its warnings and failure reports to stdout, which would corrupt --json output;
    # a failure is reported by RunDiverged instead.
    printing = exu.config.printToConsole
    exu.config.printToConsole = False
    try:
        with interrupt.solver_section():
            exu.SolveDynamic(mbs, ss, solverType=_solver_type(protocol), storeSolver=True, showHints=False,
                             showCausingItems=False)
    except Exception as error:  # Exudyn raises several types (SolverError, errors from user functions)
        # a KeyboardInterrupt raised inside a user function reaches us wrapped in Exudyn's error text
        if interrupt.requested() or "KeyboardInterrupt" in str(error):
            interrupt.set_requested(interrupt.signal_number() or 2)
            interrupt.check(f"run interrupted at t = {float(mbs.systemData.GetTime()):.6g} s")
        if watchdog.failed_at is not None:  # the kernel's watchdog stopped it
            raise diagnose("the state became non-finite") from None
        raise diagnose(f"the solver stopped ({_solver_reason(error)})") from None
    finally:
        exu.config.printToConsole = printing
    interrupt.check(f"run interrupted at t = {float(mbs.systemData.GetTime()):.6g} s")
    if watchdog.failed_at is not None:
        raise diagnose("the state became non-finite")
    solver = mbs.sys["dynamicSolver"]
    # currentStepIndex counts from 1 and ends one past the last step
    return {"steps": int(solver.it.currentStepIndex) - 1, "newton_iterations": int(solver.it.newtonStepsCount),
            "jacobian_updates": int(solver.it.newtonJacobiCount), "solve_wall_s": wallclock.perf_counter() - solve_start,
            "solver": protocol.solver, "newton_absolute_tolerance": newton_tolerance,
            # the form the fluxes took ('auto' chooses by the step: coupling.solver_settings.flux_form_chosen)
            "flux_equations": items.generator.flux_equations,
            # the profile asked for may fall back to the reference path (RunProtocol.solver_profile)
            "solver_path": "fast" if items.jacobian_per_step else "reference"}


def run_summary(result: RunResult) -> dict:
    """The JSON object of ``gearsig run --json``."""
    speeds = result.metadata["mean_speed_rpm"]
    if len(result.metadata.get("stages", ())) > 1:  # a chain: the first stage's input and the last stage's output
        n = len(result.metadata["stages"])
        speeds = {"carrier": speeds["s1.input"], "sun": speeds[f"s{n}.output"]}
    return {"mean_speed_sun_rpm": speeds["sun"], "mean_speed_carrier_rpm": speeds["carrier"],
            "mean_torque_Nm": result.metadata["mean_torque_Nm"],
            "lines": [line_record(line) for line in result.lines],
            "min_mesh_force_N": result.metadata["min_mesh_force_N"],
            "load_sharing": result.metadata.get("load_sharing"),
            "load_sharing_factor": result.metadata.get("load_sharing_factor"),
            "solver_statistics": result.metadata["solver_statistics"],
            **({"step_choice": result.metadata["step_choice"]} if "step_choice" in result.metadata else {}),
            "wall_s": result.metadata["wall_s"],
            "fidelity": result.metadata.get("fidelity", "torsional"),
            **{key: result.metadata[key] for key in WIND_SUMMARY_KEYS if key in result.metadata},
            **{key: result.metadata[key] for key in ("planar_model", "bearing_force_N", "reaction_force_N")
               if key in result.metadata},
            **({"rotor_circuit": result.metadata["rotor_circuit"]} if "rotor_circuit" in result.metadata else {})}
