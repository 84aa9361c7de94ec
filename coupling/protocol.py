"""The run protocol: what a run does with the hardware (load level, timing, sampling, solver).

Kept apart from the parameters (what the hardware is) as in PyBaMM's experiments:
the same drive train can be run under many protocols.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from mbs_models.kernel_cache import KERNEL_CHOICES
from mbs_models.validation import ParameterError, quantity, require_choice, require_finite, require_positive

SOLVERS = ("generalized_alpha", "rk44")
STIFFNESS_CHOICES = ("varying", "constant")
SOLVER_PROFILES = ("fast", "reference")
FAULT_LINES = ("auto", "all")
FLUX_EQUATIONS = ("auto", "kernel", "separate")  # coupling.solver_settings
STEP_RULES = ("accuracy", "fixed")  # coupling.solver_settings.choose_run_step


MAX_SOLVER_STEPS = 2 ** 31 - 1  # Exudyn counts steps in a 32-bit int: beyond it the run "diverges" at t < 0


@dataclass(frozen=True)
class RunProtocol:
    """How one drive-train run goes (docs/model.md section 6).

    load : carrier drive as a fraction of the rated generator torque (1.0 = 26 N·m at the generator,
        i.e. a carrier torque of ratio × 26 N·m); 0 = no drive
    settle_time : simulated time before the record starts [s]
    record_time : recorded time [s]; its inverse is the frequency resolution
    sample_rate : output sampling rate [Hz]; the solver's samples are low-pass filtered and
        decimated to it, so nothing above its Nyquist frequency folds back
    step : solver time step [s], with ``step_rule = 'accuracy'`` the largest one; 4e-5 s (default) is the largest
        whose rate is the 25 kHz output rate, and its line table is within 0.14 dB of 1e-5 s on the paper's
        full-load case (3 f_m; the other lines within 0.04 dB; README)
    step_rule : 'accuracy' (default): the run divides ``step`` by the smallest whole number n (1 to 8) for which
        the predicted line error of the linearised gear train (mbs_models.step_accuracy: the generalized-α
        response against the exact one, at each declared line) is at most 0.1 dB (none: 8, with a warning); the paper's stage keeps
        4e-5 s, the GRC gearbox, whose helical pair mode lies near its 3 f_m, takes half of it. Dividing
        keeps every rate the step must divide (the output sampling, a converter's control period). The
        choice is in the result's metadata (``step_choice``). 'fixed': ``step`` as given (the rk44 solver
        always)
    solver : 'generalized_alpha' (implicit, the default) or 'rk44' (explicit)
    spectral_radius : numerical damping of the generalized-alpha solver at infinite frequency; None (default):
        the flux form's own (coupling.solver_settings): 0.3 for the separate flux equations, which had the
        smallest largest line error against h = 1e-5 s over the loads 0.25, 0.5, 1 and a tooth fault at 4e-5 s
        (0.18 dB, against 0.27 dB for 0.6 and 0.20 dB for 0), and the kernel form's own choice
        (benchmarks/integrator_study.py; README)
    newton_absolute_tolerance : absolute Newton tolerance; None = 1e-8 with the reference motion, 1e-4
        with absolute angles (docs/model.md section 6.2: mesh forces from angles of ~1e3 rad have a rounding floor
        near 1e-5 N, and tighter tolerances make the solver cut steps). With 1e-4 the numerical noise
        floor of the spectra sits 20 to 40 dB higher than with 1e-8 (measured on the full-load case)
    reference_motion : the stage's coordinates are deviations from the rigid motion of the start (the
        mesh deflections are then never formed by subtracting large absolute angles)
    stiffness : 'varying' (the gearbox's mesh waveform) or 'constant' (ε K_min: the paper's Fig. 7c)
    resolution : the frequency resolution asked for [Hz]; the record must be at least 1/resolution
    search_hz : half-width of the window in which each line is searched [Hz]
    current_order : highest order |n| + |p| + |q| of the eq. (36) sidebands in the line table
    solver_profile : 'fast' (default) or 'reference'. 'reference': each model part in its own Python
        user function (the flux equations' rhs, T_em as a LoadCoordinate, the meshes), numerical
        Jacobians, modified Newton: the readable path to copy and extend. 'fast': the same equations,
        arranged for speed: T_em applied inside the mesh connector's call, the connector's analytic
        Jacobian, a Jacobian every step (two Newton iterations per step instead of five), and the flux
        equations in the compiled kernel (one iteration a step; ``flux_equations``) or, separate, as a
        matrix set once per step (``add_generator(flux_equations='matrix')``). Its line table equals the
        reference path's within 0.02 dB (measured at full load, 1 s + 10 s: 0.011 dB with the fluxes in the
        kernel, 0.001 dB separate; tests/test_drivetrain.py; README). It takes
        effect with the torsional stage and the generalized-alpha solver; otherwise the run uses the
        reference path (the planar stage's with a Jacobian every step: modified Newton reusing one left a
        broadband floor 70 dB above the lines). With an output shaft the generator torque keeps its
        LoadCoordinate
    kernels : how the fast profile evaluates the mesh law: 'auto' (default; numba when importable, else plain
        Python), 'numba', 'c', 'python' (kernels generated from the law's description, mbs_models.kernels: the
        same law as straight-line float code, compiled by numba, run as Python with the step's user functions
        compiled by the system C compiler, or run as Python: mbs_models.kernel_cache.resolve_backend) or 'none' (the readable Python user functions). A
        user's stiffness function has no kernel and runs on the readable functions whatever is chosen
    flux_equations : 'auto' (default), 'kernel' or 'separate': the fluxes inside the stage's compiled mesh
        kernel (fast profile, generated kernels, generator on the sun; one Newton iteration a step, no pre-step)
        or as their own ODE1 block; 'auto' takes the kernel form (its ψ by the trapezoidal rule, as the ODE1
        block's: as close to h = 1e-5 s as the separate form, at about two thirds of its time; docs/model.md
        section 12.5) wherever it can be built, else the separate form
    fault_lines : 'auto' (default): the line table lists the fault lines of the kinds of fault the run has
        (:mod:`coupling.fault_lines`); 'all': every family's, also in a healthy run (for comparison)
    """

    load: float = 1.0
    settle_time: float = 1.0
    record_time: float = 10.0
    sample_rate: float = 25000.0
    step: float = 4e-5
    solver: str = "generalized_alpha"
    spectral_radius: float | None = None
    newton_absolute_tolerance: float | None = None
    reference_motion: bool = True
    stiffness: str = "varying"
    resolution: float = 0.1
    search_hz: float = 0.3
    current_order: int = 1
    solver_profile: str = "fast"
    kernels: str = "auto"
    fault_lines: str = "auto"
    flux_equations: str = "auto"
    step_rule: str = "accuracy"

    UNITS: ClassVar[dict[str, str]] = {"settle_time": "s", "record_time": "s", "sample_rate": "Hz", "step": "s",
                                       "resolution": "Hz", "search_hz": "Hz"}

    def __post_init__(self):
        require_finite("load", self.load)
        if self.load < 0.0:
            raise ParameterError("load", self.load, "must be >= 0 (a fraction of the rated generator torque; "
                                                    "the drive train generates)")
        if self.settle_time < 0.0 or not math.isfinite(self.settle_time):
            raise ParameterError("settle_time", quantity(self.settle_time, "s"), "must be >= 0 s")
        require_positive("record_time", self.record_time, "s")
        require_positive("sample_rate", self.sample_rate, "Hz")
        require_positive("step", self.step, "s")
        require_choice("solver", self.solver, SOLVERS)
        if self.spectral_radius is not None:
            radius = require_finite("spectral_radius", self.spectral_radius)
            if not 0.0 <= radius <= 1.0:
                raise ParameterError("spectral_radius", radius, "must be in [0, 1]")
        if self.newton_absolute_tolerance is not None:
            require_positive("newton_absolute_tolerance", self.newton_absolute_tolerance)
        require_choice("stiffness", self.stiffness, STIFFNESS_CHOICES)
        require_choice("solver_profile", self.solver_profile, SOLVER_PROFILES)
        require_choice("kernels", self.kernels, KERNEL_CHOICES)
        require_choice("fault_lines", self.fault_lines, FAULT_LINES)
        require_choice("flux_equations", self.flux_equations, FLUX_EQUATIONS)
        require_choice("step_rule", self.step_rule, STEP_RULES)
        require_positive("resolution", self.resolution, "Hz")
        if self.record_time * self.resolution < 1.0 - 1e-9:
            raise ParameterError("record_time", quantity(self.record_time, "s"),
                                 f"too short for a {self.resolution:g} Hz resolution: needs at least "
                                 f"1/resolution = {1.0 / self.resolution:g} s")
        if self.search_hz < 0.3:
            raise ParameterError("search_hz", quantity(self.search_hz, "Hz"),
                                 "must be >= 0.3 Hz (docs/model.md section 6: the predictions carry the base-radius mismatch)")
        if self.current_order < 1:
            raise ParameterError("current_order", self.current_order, "must be >= 1")
        decimation = self.decimation
        if abs(decimation * self.step * self.sample_rate - 1.0) > 1e-9:
            raise ParameterError("sample_rate", quantity(self.sample_rate, "Hz"),
                                 f"the solver rate 1/step = {1.0 / self.step:g} Hz must be an integer multiple of "
                                 f"the sampling rate")
        settle_samples = self.settle_time * self.sample_rate
        if abs(settle_samples - round(settle_samples)) > 1e-6:
            raise ParameterError("settle_time", quantity(self.settle_time, "s"),
                                 "must hold a whole number of samples at the sampling rate")
        samples = self.record_time * self.sample_rate
        if abs(samples - round(samples)) > 1e-6:
            raise ParameterError("record_time", quantity(self.record_time, "s"),
                                 "must hold a whole number of samples at the sampling rate")
        steps = self.total_time / self.step
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ParameterError("step", quantity(self.step, "s"), "settle_time + record_time must be a whole number of steps")
        if round(steps) > MAX_SOLVER_STEPS:
            raise ParameterError("record_time", quantity(self.record_time, "s"),
                                 f"settle_time + record_time = {self.total_time:g} s is {round(steps):.4g} steps of "
                                 f"{self.step:g} s: more than the solver counts (2^31 − 1 = {MAX_SOLVER_STEPS} "
                                 f"steps, a 32-bit integer); the longest run at this step is "
                                 f"{MAX_SOLVER_STEPS * self.step:.0f} s")

    @property
    def newton_tolerance(self) -> float:
        """The absolute Newton tolerance in force: the given one, or the formulation's default."""
        if self.newton_absolute_tolerance is not None:
            return self.newton_absolute_tolerance
        return 1e-8 if self.reference_motion else 1e-4

    @property
    def total_time(self) -> float:
        return self.settle_time + self.record_time

    @property
    def decimation(self) -> int:
        """Solver steps per output sample."""
        return max(1, int(round(1.0 / (self.step * self.sample_rate))))

    @property
    def number_of_steps(self) -> int:
        return int(round(self.total_time / self.step))

    @property
    def record_samples(self) -> int:
        return int(round(self.record_time * self.sample_rate))

    def check_lines(self, highest_line_hz: float) -> None:
        """Refuse a sampling rate below twice the highest line asked for."""
        if self.sample_rate < 2.0 * highest_line_hz:
            raise ParameterError("sample_rate", quantity(self.sample_rate, "Hz"),
                                 f"must be at least twice the highest line asked for, 2 × {highest_line_hz:.1f} Hz "
                                 f"= {2.0 * highest_line_hz:.1f} Hz")


# ------------------------------------------------------------------------------------------ memory
# Peak memory per solver step [bytes] of a single planetary stage with N planets: every sensor keeps the whole
# run in memory (the settling included) and the post-processing forms its series from it. Measured as the
# peak-RSS difference of two runs of the paper's 3-planet stage (settle 0, records 2.5 s and 5 s; 0.4 s and
# 1.2 s planar): 1131 B/step torsional, 1690 B/step planar. Each parallel stage counts as a one-planet one.
_BYTES_PER_STEP = {"torsional": (8 * 60, 8 * 30), "planar": (8 * 85, 8 * 42)}  # (per stage, per planet)
RUN_MEMORY_BASE_BYTES = 150 * 1024 ** 2  # the interpreter, Exudyn and numpy before a run (measured ~80-130 MB)


def _stages_and_planets(params) -> tuple[int, int]:
    """The number of gear stages and of planets in ``params.gearbox`` (a single stage or a chain)."""
    gearbox = params.gearbox
    stages = getattr(gearbox, "stages", None)
    if stages is None:
        return 1, len(getattr(gearbox, "planet_angles", ()) or ()) or 1
    planets = 0
    for stage in stages:
        inner = getattr(stage, "gearbox", stage)
        planets += len(getattr(inner, "planet_angles", ()) or ()) or 1
    return len(stages), planets


def run_memory_bytes(params, protocol: RunProtocol) -> float:
    """An estimate of a run's peak memory [bytes]: base + number_of_steps × (a + b N_planets) per step
    (:data:`_BYTES_PER_STEP`, measured; summed over a chain's stages)."""
    stages, planets = _stages_and_planets(params)
    per_stage, per_planet = _BYTES_PER_STEP.get(getattr(params, "fidelity", "torsional"), _BYTES_PER_STEP["planar"])
    return RUN_MEMORY_BASE_BYTES + protocol.number_of_steps * (stages * per_stage + planets * per_planet)


def available_memory_bytes() -> float | None:
    """The memory this machine can give a new process now [bytes] (Linux MemAvailable; else the physical
    memory; None if unknown)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        import os
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_run_memory(params, protocol: RunProtocol, available: float | None = None) -> float:
    """Refuse, before anything is built, a run whose estimated peak memory (:func:`run_memory_bytes`)
    exceeds what the machine has available (``available`` [bytes], default :func:`available_memory_bytes`):
    it would otherwise be killed, or swap for hours, at the end of its solve. Returns the estimate [bytes]."""
    need = run_memory_bytes(params, protocol)
    have = available_memory_bytes() if available is None else available
    if have is not None and need > have:
        gb = 1024.0 ** 3
        per_second = (need - RUN_MEMORY_BASE_BYTES) / protocol.total_time
        longest = max(0.0, (have - RUN_MEMORY_BASE_BYTES) / per_second)
        raise ParameterError("record_time", quantity(protocol.record_time, "s"),
                             f"a run of {protocol.total_time:g} s at a {protocol.step:g} s step keeps "
                             f"{protocol.number_of_steps:.4g} solver steps in memory, about {need / gb:.1f} GB, "
                             f"more than the {have / gb:.1f} GB this machine has available; the longest run that "
                             f"fits is about {longest:.0f} s (settle + record): shorten --record, or split it "
                             f"into several runs")
    return need
