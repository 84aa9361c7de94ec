"""Benchmark of a whole drive-train run: the paper's full-load case, Exudyn against a compiled fixed-step model.

    python benchmarks/run.py                 # full case: 1 s settle + 10 s record (a few minutes in all)
    python benchmarks/run.py --quick         # a short check of everything
    python benchmarks/run.py --profiles fast --no-tables --no-fault
    python benchmarks/run.py --profiles fast --no-tables --no-fault --pairs 5   # + 5 interleaved pairs vs RK4
    python benchmarks/run.py --fault tooth_crack:gear=sun,tooth=0,stiffness_loss=0.3 --profiles fast --no-tables

Prints, per Exudyn run ('reference': the readable profile; 'fast-readable': the fast profile with the readable
Python mesh functions, ``kernels='none'``; 'fast': the default, generated kernels, mbs_models.kernels):
* wall seconds of the whole process (a fresh Python that imports, builds, solves and post-processes, as a
  user's run does), wall seconds of run_drivetrain, per simulated second, µs per step, Newton iterations and
  Jacobian updates per step (Exudyn's own counters), and the peak resident memory of that process;
* the whole process's fixed parts, measured as they happen: interpreter start, imports, numba's import, the
  kernels' load, the build and the post-processing;
* µs per step split: for the separate flux equations into the solver's own part, the mesh force function
  (T_em included), the Jacobian and the pre-step (each replayed alone on inputs recorded in a short run,
  times its calls per step); for the fluxes in the kernel into Exudyn's C++, the crossings into Python and the
  user functions' bodies (C builtins, mbs_models.kernel_native; else the Python glue around the compiled
  kernels), by stand-ins (:func:`kernel_form_split`), and where the user functions are C++ functions Exudyn
  calls directly (mbs_models.kernel_cpp) the same runs a tier down, as C builtins, for what that saves; the
  post-processing's share of the mesh histories;
* the compiled reference of benchmarks/numba_reference.py (the same equations as a numba RK4 at a fixed step
  that resolves the 45 kHz planet modes; 8e-6 s equals 4e-6 s within 0.01 dB), whole process with its
  compiled code cached, healthy and with a cracked planet tooth, and the ratios to it (at most 1.0, goal 0.8);
* with ``--scipy``, the scipy solve_ivp implementation of benchmarks/scipy_reference.py (LSODA) on the same
  case, whose line table must agree within 1 dB (about 7 minutes);
* cost per step for 3, 4 and 6 planets, for 1, 2 and 3 stages of a chain (the GRC 750 kW gearbox cut after
  each stage), and cost against simulated time (all fast profile, short runs);
* with ``--fault KIND:KEY=VALUE,...`` (as ``gearsig run --fault``; repeatable): each profile's case is also
  run with those faults, right after the healthy one, and the faulty/healthy time ratio printed (a faulty
  planet's meshes can no longer share one stiffness call with the others).

The machine is usually shared: ratios are only meaningful within one run of this script.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DEFAULT_STEPS = {"reference": 2e-5, "fast": 4e-5}  # the reference profile at the step its convergence study chose
LINE_TOLERANCE_DB = 1.0


def _gearbox_variant(planets: int):
    """The paper's parameters with ``planets`` equally spaced planets (4: examples/four_planets.toml; 6 does
    not assemble with 34/70 teeth, (34 + 70)/6 is not an integer, so the mismatch is accepted)."""
    from coupling.presets import get_preset
    params = get_preset("daneshi_far_2012")
    if planets == 3:
        return params
    if planets == 4:
        from coupling.config import load_config
        return load_config(os.path.join(ROOT, "examples", "four_planets.toml"))
    angles = tuple(2.0 * math.pi * k / planets for k in range(planets))
    gearbox = dataclasses.replace(params.gearbox, planet_angles=angles, accept_assembly_mismatch=True)
    return dataclasses.replace(params, gearbox=gearbox, name=f"{planets}_planets")


def _chain_variant(stages: int):
    """The GRC 750 kW gearbox (examples/grc_750kw.toml) cut after ``stages`` stages (1, 2 or 3), the
    generator on the last stage's output (through that stage's output shaft)."""
    from coupling.config import load_config
    from mbs_models.gearbox import GearboxChain
    params = load_config(os.path.join(ROOT, "examples", "grc_750kw.toml"))
    return dataclasses.replace(params, gearbox=GearboxChain(params.gearbox.stages[:stages]), name=f"grc_{stages}_stages")


def child(spec: dict) -> dict:
    """One Exudyn run in this process; returns its figures (used through a subprocess)."""
    if spec.get("split_only"):
        from coupling.protocol import RunProtocol
        from coupling.solver_settings import flux_form_chosen
        if flux_form_chosen(RunProtocol(**spec["protocol"]), "torsional"):
            return kernel_form_split(spec)
        return step_split(spec)
    fixed = {}
    start = time.perf_counter()
    import coupling.run as run_module
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain, run_summary
    fixed["import_s"] = time.perf_counter() - start  # the package, Exudyn and numpy (numba is not imported yet)
    fixed.update(numba_import_s=0.0, kernel_load_s=0.0, post_process_s=0.0, mesh_history_s=0.0)
    _time_fixed_parts(run_module, fixed)
    params = _chain_variant(spec["stages"]) if spec.get("stages") else _gearbox_variant(spec.get("planets", 3))
    if spec.get("faults"):
        from coupling.commands.common import parse_fault
        params = dataclasses.replace(params, faults=tuple(parse_fault(t) for t in spec["faults"]))
    protocol = RunProtocol(**spec["protocol"])
    start = time.perf_counter()
    result = run_drivetrain(params, protocol, mesh_modifiers=_modifiers(spec, params))
    wall = time.perf_counter() - start
    st = result.metadata["solver_statistics"]
    out = {"run_wall_s": wall, "solve_wall_s": st["solve_wall_s"], "steps": st["steps"],
           "newton_iterations": st["newton_iterations"], "jacobian_updates": st["jacobian_updates"],
           "kernels": st.get("kernels", "none"),
           "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
           "lines": [[line.signal, line.name, line.level_db] for line in result.lines],
           "mean_torque_Nm": result.metadata["mean_torque_Nm"], "fixed": fixed,
           "mean_speed_sun_rpm": run_summary(result)["mean_speed_sun_rpm"]}
    return out


def _time_fixed_parts(run_module, fixed: dict) -> None:
    """Time the run's fixed parts as they happen: the cached kernels' load (mbs_models.kernel_cache.load_source;
    a load that imports numba, for its JIT cache, counts as numba's import), and the post-processing
    (coupling.run's post-processor: currents, T_em, mesh forces, spectra, lines)."""
    import mbs_models.kernel_cache as cache
    load = cache.load_source

    def timed_load(source, arity, backend="numba"):
        # a kernel compiled ahead of time loads without numba (mbs_models.kernel_aot); a load that imports
        # numba (its JIT cache) is counted as numba's import
        had_numba = "numba" in sys.modules
        start = time.perf_counter()
        out = load(source, arity, backend)
        imported = not had_numba and "numba" in sys.modules
        fixed["numba_import_s" if imported else "kernel_load_s"] += time.perf_counter() - start
        return out
    cache.load_source = timed_load
    import mbs_models.kernels as kernels
    kernels.load_source = timed_load
    import coupling.generator as generator
    import mbs_models.stage_items as stage_items
    history = stage_items.PlanetaryStageItems.mesh_history

    def timed_history(self, mbs):  # part of the post-processing: the stages' mesh histories
        start = time.perf_counter()
        out = history(self, mbs)
        fixed["mesh_history_s"] += time.perf_counter() - start
        return out
    stage_items.PlanetaryStageItems.mesh_history = timed_history
    name = "post_process" if hasattr(run_module, "post_process") else "_post_process"  # the one post-processor
    post = getattr(run_module, name, None)
    if post is not None:
        def timed_post(*args, **kwargs):
            start = time.perf_counter()
            out = post(*args, **kwargs)
            fixed["post_process_s"] += time.perf_counter() - start
            return out
        setattr(run_module, name, timed_post)
    del generator


def _kernel_arrays(generator) -> tuple:
    """The flux-form kernel's array arguments after the runtime floats: the rotor voltages, then the
    trapezoidal flux state when the run has one (mbs_models.flux_trapezoid)."""
    state = getattr(generator, "flux_state", None)
    return (generator.rotor_voltage,) + ((state,) if state is not None else ())


def _kernel_form_run(spec: dict, seconds: float, variant: str) -> dict:
    """One short kernel-form run in this process with the mesh connector's user functions as they are
    ('full'; 'counted' wraps them to count their calls and record their inputs), replaced by stand-ins that return a fixed result through the same crossing ('stand-in': Python
    entered, arguments converted, the fixed tuple and a reused MatrixContainer handed back), or those stand-ins
    plus a second stand-in connector on the same nodes ('stand-in x2'). Returns
    µs per step, Newton iterations per step and the calls per step of each function (with their recorded
    inputs for 'full')."""
    import exudyn as exu
    import numpy as np

    from coupling.drivetrain import add_drivetrain
    from coupling.protocol import RunProtocol
    from coupling.run import simulation_settings
    params = _gearbox_variant(spec.get("planets", 3))
    protocol = RunProtocol(**dict(spec["protocol"], settle_time=0.0, record_time=seconds, resolution=1.0 / seconds))
    mbs = exu.SystemContainer().AddSystem()
    # 'builtins' and 'counted': the user functions one tier down, as C builtins (GEARSIG_KERNEL_CPP=0), so that
    # Python calls them as Exudyn would without the C++ tier (mbs_models.kernel_cpp)
    below = variant in ("builtins", "counted")
    saved = os.environ.get("GEARSIG_KERNEL_CPP")
    if below:
        os.environ["GEARSIG_KERNEL_CPP"] = "0"
    try:
        items = add_drivetrain(mbs, params, protocol, mesh_modifiers=_modifiers(spec, params))
    finally:
        if below:
            if saved is None:
                del os.environ["GEARSIG_KERNEL_CPP"]
            else:
                os.environ["GEARSIG_KERNEL_CPP"] = saved
    kern = items.stage.extra["flux_form"]
    connector = items.stage.mesh_connectors[0]
    size = kern.layout["size"]
    force = mbs.GetObjectParameter(connector, "forceUserFunction")["function"]
    jacobian = mbs.GetObjectParameter(connector, "jacobianUserFunction")["function"]
    calls = {"force": 0, "jacobian": 0}
    recorded = {"force": [], "jacobian": []}
    state = [[float(x) for x in mbs.GetObjectParameter(connector, "nodeNumbers")]]  # unused: keeps the shape
    if variant == "counted":
        def counted(name, function):
            def wrapper(*args):
                calls[name] += 1
                if len(recorded[name]) < 3000:
                    recorded[name].append(args)
                return function(*args)
            return wrapper
        mbs.SetObjectParameter(connector, "forceUserFunction", counted("force", force))
        mbs.SetObjectParameter(connector, "jacobianUserFunction", counted("jacobian", jacobian))
    elif variant not in ("full", "builtins"):
        # the connector's forces at the start, frozen
        q0, v0 = [0.0] * size, [0.0] * size
        f0 = kern.layout["fluxes"]
        v0[f0:] = list(mbs.GetNodeParameter(items.generator.flux_node, "initialCoordinates_t"))
        fixed = tuple(kern.force(0.0, *q0, *v0, *kern.arguments, *_kernel_arrays(items.generator)))
        # constant forces have a zero Jacobian: the stand-in stays consistent, so Newton still takes one
        # iteration, and a matrix of the same size crosses into Exudyn as in the full run
        def stand_ins(result):
            container = exu.MatrixContainer()
            matrix = np.zeros((size, size))

            def force_stand_in(mbs_, t, item, q, q_t):
                calls["force"] += 1
                return result

            def jacobian_stand_in(mbs_, t, item, q, q_t, f_ode2, f_ode2_t):
                calls["jacobian"] += 1
                container.SetWithDenseMatrix(matrix, True)
                return container
            return force_stand_in, jacobian_stand_in
        force_stand_in, jacobian_stand_in = stand_ins(fixed)
        mbs.SetObjectParameter(connector, "forceUserFunction", force_stand_in)
        mbs.SetObjectParameter(connector, "jacobianUserFunction", jacobian_stand_in)
        if variant == "stand-in x2":  # a second connector on the same nodes: one more set of crossings
            from exudyn.itemInterface import ObjectGenericODE2
            twin_force, twin_jacobian = stand_ins((0.0,) * size)
            mbs.AddObject(ObjectGenericODE2(nodeNumbers=[int(n) for n in mbs.GetObjectParameter(connector, "nodeNumbers")],
                                            massMatrix=np.zeros((size, size)), forceUserFunction=twin_force,
                                            jacobianUserFunction=twin_jacobian))
        items.stage.extra["step_hook"][0] = None
    del state
    mbs.Assemble()
    ss = simulation_settings(protocol, jacobian_per_step=True, kernel_form=True)
    start = time.perf_counter()
    exu.SolveDynamic(mbs, ss, solverType=exu.DynamicSolverType.GeneralizedAlpha, storeSolver=True)
    wall = time.perf_counter() - start
    it = mbs.sys["dynamicSolver"].it
    steps = int(it.currentStepIndex) - 1
    return {"us_per_step": 1e6 * wall / steps, "newton_per_step": int(it.newtonStepsCount) / steps,
            "calls_per_step": {k: v / steps for k, v in calls.items()}, "recorded": recorded,
            "functions": {"force": force, "jacobian": jacobian}, "kernels": kern, "voltage": _kernel_arrays(items.generator)}


def kernel_form_split(spec: dict, seconds: float = 0.1, rounds: int = 3) -> dict:
    """The kernel form's step split into Exudyn's C++, the crossings into Python and the Python bodies and glue,
    by stand-ins (:func:`_kernel_form_run`, rounds interleaved, medians): crossings = the stand-in run with a
    second stand-in connector on the same nodes minus the stand-in run (one more set of the same crossings);
    C++ = the stand-in run minus the crossings (both differences taken within each round, then their median);
    bodies and glue = the full run minus the stand-in run. ``resolved`` is False when a part comes out
    negative or smaller than the rounds' spread: the machine's noise, not a split.
    (Removing the user functions instead is no floor: Exudyn then differentiates the connector numerically.)
    The bodies alone (the compiled kernels called on the recorded inputs, times their calls per step) split the
    last part into the kernels and the Python glue around them (argument unpacking, the counter, the
    container's fill). Where the user functions are C builtins (mbs_models.kernel_native) there is no glue:
    the last part is then what their bodies cost beyond the stand-ins' (a Python frame and the container's
    fill, about 1 µs a Jacobian call, which the crossings hold), and the bodies alone are the builtins called
    on the recorded inputs (Exudyn's lists read, the tuple built and the container filled included)."""
    import statistics

    from mbs_models.kernel_native import user_function_tier
    runs = {"full": [], "stand-in": [], "stand-in x2": []}
    if user_function_tier(_kernel_form_run(spec, 0.01, "full")["functions"]["force"]) == "c++":
        runs["builtins"] = []  # the same run a tier down: what the C++ tier saves
    last = None
    for _ in range(rounds):
        for variant in runs:
            r = _kernel_form_run(spec, seconds, variant)
            runs[variant].append(r)
            if variant == "full":
                last = r
    med = {k: statistics.median(r["us_per_step"] for r in v) for k, v in runs.items()}
    last = _kernel_form_run(spec, seconds, "counted")  # calls per step and recorded inputs (a wrapper slows it)
    kern, voltage = last["kernels"], last["voltage"]
    import numpy as np
    matrix = np.zeros((kern.layout["size"],) * 2)
    body = {}
    # the user functions as C builtins (mbs_models.kernel_native): their whole bodies, Exudyn's lists read and
    # the tuple built included; else the compiled kernels alone, without the Python glue around them
    native = all(type(f).__name__ == "builtin_function_or_method" for f in last["functions"].values())
    for name, args_list in last["recorded"].items():
        if not args_list:
            continue
        best = math.inf
        function = last["functions"][name]
        for _ in range(3):
            start = time.perf_counter()
            if native:
                for args in args_list:
                    function(*args)
            elif name == "force":
                for (_m, t, _i, q, q_t) in args_list:
                    kern.force(t, *q, *q_t, *kern.arguments, *voltage)
            else:
                for (_m, t, _i, q, q_t, a, b) in args_list:
                    kern.jacobian(t, *q, *q_t, a, b, *kern.arguments, *voltage, matrix)
            best = min(best, (time.perf_counter() - start) / len(args_list))
        body[name] = 1e6 * best * last["calls_per_step"][name]
    # the differences within each round, then their median: the machine's speed drifts between rounds (a busy
    # hour moved the medians' difference by 10 µs), much less between a round's consecutive runs
    per_round = [(x2["us_per_step"] - one["us_per_step"], 2 * one["us_per_step"] - x2["us_per_step"])
                 for one, x2 in zip(runs["stand-in"], runs["stand-in x2"])]
    crossings = statistics.median(c for c, _ in per_round)
    cpp_part = statistics.median(c for _, c in per_round)
    spread = max(max(r["us_per_step"] for r in v) - min(r["us_per_step"] for r in v) for v in runs.values())
    tier = user_function_tier(runs["full"][-1]["functions"]["force"])
    direct = {}
    if "builtins" in med:  # the C++ tier: no crossing for the force calls, the Jacobian's object return left
        direct = {"builtins_us_per_step": med["builtins"], "direct_saving_us_per_step": med["builtins"] - med["full"]}
    return {"form": "kernel", "us_per_step": med["full"], "cpp_us_per_step": cpp_part, "tier": tier,
            "rounds_spread_us_per_step": spread,
            # a part that comes out negative, or smaller than the rounds' spread, is the machine's noise
            "resolved": cpp_part > 0 and crossings > 0 and spread < min(cpp_part, crossings),
            **direct,
            "crossings_us_per_step": crossings, "python_us_per_step": med["full"] - med["stand-in"],
            "kernel_bodies_us_per_step": body, "calls_per_step": last["calls_per_step"],
            "bodies": "native user functions" if native else "compiled kernels",
            "newton_per_step": {k: statistics.median(r["newton_per_step"] for r in v) for k, v in runs.items()},
            "runs_us_per_step": med,
            "kernels": kern.backend}


def step_split(spec: dict, seconds: float = 0.1, replay: int = 3000) -> dict:
    """µs per step of each Python part of a fast-path step: the mesh connector's force function (T_em
    included), its Jacobian, the pre-step (flux matrix, voltage, watchdog); the solver's own part is the rest.

    A short run of the same case counts the calls and records the first ``replay`` inputs of each function;
    after it, each function is called again on its recorded inputs and timed (the bodies without the solver
    around them). Parts per step = time per call × calls per step."""
    import exudyn as exu

    from coupling.drivetrain import add_drivetrain
    from coupling.generator import initialize_flux_rates
    from coupling.protocol import RunProtocol
    from coupling.run import _Watchdog, simulation_settings
    params = _gearbox_variant(spec.get("planets", 3))
    protocol = RunProtocol(**dict(spec["protocol"], settle_time=0.0, record_time=seconds, resolution=1.0 / seconds))
    mbs = exu.SystemContainer().AddSystem()
    items = add_drivetrain(mbs, params, protocol, mesh_modifiers=_modifiers(spec, params))
    watchdog = _Watchdog(items.stage.node_sun, items.generator.flux_node, None, every_step=items.generator.pre_step)
    connector = items.stage.mesh_connectors[0]
    parts = {"force": mbs.GetObjectParameter(connector, "forceUserFunction")["function"],
             "pre_step": watchdog.function}
    jac = mbs.GetObjectParameter(connector, "jacobianUserFunction")
    if isinstance(jac, dict) and callable(jac.get("function")):
        parts["jacobian"] = jac["function"]
    from bench_stage import Recorder  # benchmarks/ is this script's directory
    recorder = Recorder(replay)
    recording = recorder.wrap
    mbs.SetObjectParameter(connector, "forceUserFunction", recording("force", parts["force"]))
    if "jacobian" in parts:
        mbs.SetObjectParameter(connector, "jacobianUserFunction", recording("jacobian", parts["jacobian"]))
    mbs.SetPreStepUserFunction(recording("pre_step", parts["pre_step"]))
    mbs.Assemble()
    initialize_flux_rates(mbs, items.generator)
    ss = simulation_settings(protocol, jacobian_per_step=items.jacobian_per_step)
    exu.SolveDynamic(mbs, ss, solverType=exu.DynamicSolverType.GeneralizedAlpha, storeSolver=True)
    steps = int(mbs.sys["dynamicSolver"].it.currentStepIndex) - 1
    out = recorder.timed(steps)
    out["kernels"] = "none" if items.stage.extra.get("kernels") is None else items.stage.extra["kernels"].backend
    return out


def _modifiers(spec: dict, params):
    if not spec.get("fault"):
        return None
    sys.path.insert(0, HERE)
    from integrator_study import tooth_fault
    return tooth_fault(params)


def _user_environment() -> dict:
    """The children's environment: this one, but with Python's bytecode cache on, as on a user's machine (an
    environment with PYTHONDONTWRITEBYTECODE set compiles the package's ~60 modules from source in every
    process, 0.14 s here, which a pip install or a second run does not)."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def exudyn_case(protocol: dict, planets: int = 3, stages: int = 0, faults: list | None = None,
                **extra) -> dict:
    """Run :func:`child` in a fresh Python and time the whole process (``stages`` > 0: the GRC chain cut
    after that many stages instead of the paper's stage; ``faults``: ``--fault`` texts; ``extra``:
    fault (the benchmark's cracked planet tooth), split)."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--child",
                           json.dumps({"protocol": protocol, "planets": planets, "stages": stages,
                                       "faults": faults or [], **extra})],
                          capture_output=True, text=True, cwd=ROOT, env=_user_environment())
    process_wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"the Exudyn case failed:\n{proc.stderr[-3000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = process_wall
    if extra.get("split") and protocol.get("solver_profile") == "fast":  # in a process of its own: not timed above
        proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--child",
                               json.dumps({"protocol": protocol, "planets": planets, "stages": stages, **extra, "split_only": True})],
                              capture_output=True, text=True, cwd=ROOT, env=_user_environment())
        if proc.returncode != 0:
            raise RuntimeError(f"the step split failed:\n{proc.stderr[-3000:]}")
        out["split"] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def protocol_dict(settle: float, record: float, step: float, profile: str, kernels: str = "auto",
                  flux_equations: str = "auto") -> dict:
    return {"settle_time": settle, "record_time": record, "step": step, "resolution": 1.0 / record,
            "solver_profile": profile, "kernels": kernels, "flux_equations": flux_equations}


def compiled_case(settle: float, record: float, step: float, fault: bool = False) -> dict:
    """benchmarks/numba_reference.py (fixed-step RK4, numba) in a fresh Python, whole process timed. Its
    compiled code is cached on disk, as a user's would be after the first run (call once to warm)."""
    args = [sys.executable, os.path.join(HERE, "numba_reference.py"), "--settle", str(settle), "--record",
            str(record), "--step", repr(step), "--json"] + (["--fault"] if fault else [])
    start = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, env=dict(_user_environment(), PYTHONPATH=ROOT))
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"the compiled reference failed:\n{proc.stderr[-3000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = wall
    return out


def machine() -> str:
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            model = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{model}, {os.cpu_count()} logical CPUs (nproc), Python {platform.python_version()}"


def _print_split_noise(split: dict) -> None:
    if not split.get("resolved", True):
        print(f"    (this split is not resolved: its short runs spread by {split['rounds_spread_us_per_step']:.1f} µs a "
              f"step between rounds, as much as the parts themselves: run it again on a quieter machine)")


def print_split(r: dict) -> None:
    split = r.get("split")
    if not split:
        return
    if split.get("form") == "kernel" and "builtins_us_per_step" in split:
        # the C++ tier (mbs_models.kernel_cpp): the force calls cross into no Python; the Jacobian returns an object
        bodies = split["kernel_bodies_us_per_step"]
        cpp = split["cpp_us_per_step"]
        print(f"    per step {split['us_per_step']:5.1f} µs (short runs, medians) = Exudyn's C++ {cpp:5.1f} + the user "
              f"functions as C++ functions Exudyn calls directly (mbs_models.kernel_cpp; their bodies, the Jacobian's "
              f"container fill and its object handed back) {split['us_per_step'] - cpp:4.1f}; "
              f"the same a tier down, as C builtins Exudyn calls through Python: {split['builtins_us_per_step']:5.1f} "
              f"({split['direct_saving_us_per_step']:4.1f} µs more: the crossings; three Python stand-ins cost "
              f"{split['crossings_us_per_step']:4.1f}); the builtins alone, called on recorded inputs: "
              + ", ".join(f"{k} {v:.1f} ({split['calls_per_step'][k]:.2f} calls)" for k, v in bodies.items())
              + f" [kernels: {split['kernels']}; Newton/step full {split['newton_per_step']['full']:.2f}]")
        _print_split_noise(split)
        return
    if split.get("form") == "kernel":
        bodies = split["kernel_bodies_us_per_step"]
        native = split.get("bodies") == "native user functions"
        print(f"    per step {split['us_per_step']:5.1f} µs (short runs, medians) = Exudyn's C++ {split['cpp_us_per_step']:5.1f} "
              f"+ crossings into Python {split['crossings_us_per_step']:4.1f} + "
              + ("user functions' bodies (C builtins) beyond the stand-ins' " if native else "Python bodies and glue ")
              + f"{split['python_us_per_step']:4.1f} (" + ("the functions alone, called on recorded inputs: " if native
                                                          else "of it the compiled kernels: ")
              + ", ".join(f"{k} {v:.1f} ({split['calls_per_step'][k]:.2f} calls)" for k, v in bodies.items())
              + f") [kernels: {split['kernels']}; Newton/step full {split['newton_per_step']['full']:.2f}, "
              f"stand-ins {split['newton_per_step']['stand-in']:.2f}]")
        _print_split_noise(split)
        return
    total = 1e6 * r["solve_wall_s"] / r["steps"]
    parts = {k: split[k]["us_per_step"] for k in ("force", "jacobian", "pre_step") if k in split}
    solver = total - sum(parts.values())
    print(f"    per step {total:5.1f} µs = solver {solver:5.1f} + " + " + ".join(
        f"{k} {v:4.1f} ({split[k]['calls_per_step']:.2f} calls × {split[k]['us_per_call']:.2f} µs)"
        for k, v in parts.items()) + f" [kernels: {split['kernels']}]")
    r["split"]["solver_us_per_step"] = solver


def print_fixed(r: dict) -> None:
    """The whole process's fixed parts: interpreter start (the process's wall minus what the child measured),
    imports, numba's import and the kernels' load, the post-processing; and the build (run minus solve minus
    those)."""
    f = r.get("fixed")
    if not f:
        return
    start = r["process_wall_s"] - r["run_wall_s"] - f["import_s"]
    build = r["run_wall_s"] - r["solve_wall_s"] - f["numba_import_s"] - f["kernel_load_s"] - f["post_process_s"]
    total = r["process_wall_s"] - r["solve_wall_s"]
    print(f"    fixed {total:.2f} s = interpreter and script {start:.2f} + imports {f['import_s']:.2f} + numba import "
          f"{f['numba_import_s']:.2f} + kernel load {f['kernel_load_s']:.2f} + build, checks and the rest {build:.2f} "
          f"+ post-processing {f['post_process_s']:.2f} (of it the mesh histories {f.get('mesh_history_s', 0.0):.2f})")
    r["fixed"].update(total_s=total, interpreter_s=start, build_s=build)


def print_case(label: str, r: dict, simulated: float) -> None:
    steps = r["steps"]
    print(f"  {label:<22} process {r['process_wall_s']:6.1f} s | run {r['run_wall_s']:6.1f} s "
          f"({r['run_wall_s'] / simulated:5.2f} s per simulated s) | {1e6 * r['solve_wall_s'] / steps:6.1f} µs/step "
          f"| Newton {r['newton_iterations'] / steps:4.2f}/step | Jacobians {r['jacobian_updates'] / steps:5.3f}/step "
          f"| peak RSS {r['peak_rss_mb']:6.0f} MB")


def compare_lines(a: list, b: list) -> tuple[float, list]:
    """Largest |level difference| [dB] over the lines both tables hold, and the rows."""
    lb = {(s, n): v for s, n, v in b}
    rows = [(s, n, v, lb[(s, n)]) for s, n, v in a if (s, n) in lb]
    return max(abs(v - w) for _, _, v, w in rows), rows


PROFILES = {"reference": ("reference", "none", "separate"), "fast-readable": ("fast", "none", "separate"),
            "fast-separate": ("fast", "auto", "separate"), "fast": ("fast", "auto", "auto"),
            "fast-kernel": ("fast", "auto", "kernel")}
COMPILED_STEP = 8e-6   # RK4: 1e-5 s is unstable (the 45 kHz planet modes); 8e-6 s equals 4e-6 s within 0.01 dB


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", type=float, default=10.0, help="recorded time [s] (default 10)")
    parser.add_argument("--settle", type=float, default=1.0, help="settling time [s] (default 1)")
    parser.add_argument("--step", type=float, default=None,
                        help="solver step [s] for every profile (default: reference 2e-5, fast 4e-5)")
    parser.add_argument("--profiles", default="reference,fast-readable,fast-separate,fast",
                        help="Exudyn runs to time: 'reference' (the readable profile), 'fast-readable' (the fast "
                             "profile with the readable Python mesh functions, kernels='none'), 'fast-separate' (generated "
                             "mesh kernels, the flux equations as their own ODE1 block), 'fast' (the default), "
                             "'fast-kernel' (the fluxes inside the kernel, whatever the default)")
    parser.add_argument("--compiled-step", type=float, default=COMPILED_STEP,
                        help=f"step of the compiled RK4 reference [s] (default {COMPILED_STEP:g})")
    parser.add_argument("--no-compiled", action="store_true", help="skip the compiled RK4 reference")
    parser.add_argument("--pairs", type=int, default=0, metavar="N",
                        help="also N interleaved whole-process pairs of the default and the compiled RK4, "
                             "with each pair's ratio and their median (the figure to quote on a shared machine)")
    parser.add_argument("--no-fault", action="store_true", help="skip the tooth-fault runs")
    parser.add_argument("--scipy", action="store_true", help="also the scipy solve_ivp comparison (minutes)")
    parser.add_argument("--compare-settle", type=float, default=None,
                        help="settle [s] of the scipy comparison case (default: the benchmark's own case)")
    parser.add_argument("--compare-record", type=float, default=None,
                        help="record [s] of the scipy comparison case (default: the benchmark's own case; a "
                             "shorter one is timed and scaled linearly, e.g. --compare-settle 0.2 --compare-record 1)")
    parser.add_argument("--scipy-method", default="LSODA")
    parser.add_argument("--quick", action="store_true", help="short check: 0.2 s + 1 s and short tables")
    parser.add_argument("--no-tables", action="store_true", help="skip the planets and simulated-time tables")
    parser.add_argument("--stages-only", action="store_true",
                        help="only the table of µs per step for 1, 2 and 3 stages (the GRC chain)")
    parser.add_argument("--json", help="also write every figure to this file")
    parser.add_argument("--flux-equations", default="auto", choices=("auto", "kernel", "separate"),
                        help="the flux form of the tables' runs (planets, stages, durations; RunProtocol.flux_equations)")
    parser.add_argument("--fault", action="append", default=[], metavar="KIND:KEY=VALUE,...",
                        help="also time each profile with this fault (repeatable), as gearsig run --fault")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(json.loads(args.child))))
        return 0
    if args.stages_only:
        sys.path.insert(0, ROOT)
        figures = {"machine": machine()}
        print(f"gearsig benchmark on {figures['machine']}")
        stage_table(args, figures)
        if args.json:
            with open(args.json, "w", encoding="utf-8") as f:
                json.dump(figures, f, indent=2)
        return 0
    if args.quick:
        args.settle, args.record = 0.2, 1.0
    sys.path.insert(0, ROOT)
    profiles = [p.strip() for p in args.profiles.split(",") if p.strip()]
    simulated = args.settle + args.record
    figures: dict = {"machine": machine(), "command": " ".join([os.path.basename(sys.executable)] + sys.argv)}
    print(f"gearsig benchmark on {figures['machine']}")
    print(f"paper's full-load case: {args.settle:g} s settle + {args.record:g} s record = {simulated:g} s simulated")
    cases = {}
    # numba compiles a law's kernels once and caches them on disk; a short run warms that cache, so the
    # timed runs see what every run after a user's first one sees
    exudyn_case(protocol_dict(0.0, 0.2, DEFAULT_STEPS["fast"], "fast"))
    for label in profiles:
        profile, kernels, fluxes = PROFILES[label]
        step = args.step or DEFAULT_STEPS[profile]
        r = exudyn_case(protocol_dict(args.settle, args.record, step, profile, kernels, fluxes), split=True)
        cases[label] = r
        print_case(f"Exudyn {label} h={step:g}", r, simulated)
        print_fixed(r)
        print_split(r)
        if args.fault:
            faulty = exudyn_case(protocol_dict(args.settle, args.record, step, profile, kernels, fluxes), faults=args.fault)
            cases[f"{label}_faulty"] = faulty
            print_case(f"  with {len(args.fault)} fault(s)", faulty, simulated)
            print(f"  faulty / healthy: process {faulty['process_wall_s'] / r['process_wall_s']:.2f}x, "
                  f"solve {faulty['solve_wall_s'] / r['solve_wall_s']:.2f}x ({', '.join(args.fault)})")
    figures["cases"] = cases
    status = 0
    if "fast" in cases:
        fast = cases["fast"]
        for other in ("fast-readable", "reference"):
            if other not in cases:
                continue
            worst, rows = compare_lines(fast["lines"], cases[other]["lines"])
            print(f"  fast (kernels {fast['kernels']}) / {other}: {cases[other]['process_wall_s'] / fast['process_wall_s']:.2f}x "
                  f"faster (process), {1e6 * cases[other]['solve_wall_s'] / cases[other]['steps']:.1f} -> "
                  f"{1e6 * fast['solve_wall_s'] / fast['steps']:.1f} µs/step; lines within {worst:.3f} dB")
            figures[f"fast_vs_{other}_db"] = worst
    if not args.no_compiled:
        status |= compiled_comparison(args, cases, figures)
    if args.scipy:
        status |= scipy_comparison(args, [PROFILES[p][0] for p in profiles], cases, simulated, figures)
    if not args.no_tables:
        tables(args, figures)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
    return status


def compiled_comparison(args, cases, figures) -> int:
    """Whole-process times of the full case against the compiled RK4 reference, healthy and with a cracked
    planet tooth; the ratios (at most 1.0 of the compiled model, the goal 0.8; a fault at most 1.3 x healthy)."""
    h = args.compiled_step
    compiled_case(0.0, 0.01 if args.quick else 0.1, h)  # warm numba's on-disk cache (compiles once)
    compiled = {"healthy": compiled_case(args.settle, args.record, h)}
    fast = cases.get("fast")
    step = args.step or DEFAULT_STEPS["fast"]
    if not args.no_fault:
        compiled_case(0.0, 0.01 if args.quick else 0.1, h, fault=True)
        compiled["tooth fault"] = compiled_case(args.settle, args.record, h, fault=True)
        if fast is not None:
            exudyn_case(protocol_dict(0.0, 0.2, step, "fast"), fault=True)  # warm the fault's kernels
            cases["fast tooth fault"] = exudyn_case(protocol_dict(args.settle, args.record, step, "fast"), fault=True,
                                                    split=True)
            print_case(f"Exudyn fast, tooth fault", cases["fast tooth fault"], args.settle + args.record)
            print_split(cases["fast tooth fault"])
    status = 0
    print(f"compiled fixed-step reference (benchmarks/numba_reference.py, RK4 h={h:g} s, numba, warm cache):")
    for label, c in compiled.items():
        print(f"  {label:<12} process {c['process_wall_s']:6.1f} s | integration {c['integrate_wall_s']:6.1f} s, "
              f"{1e6 * c['integrate_wall_s'] / c['steps']:.2f} µs/step")
        runs = ({name: r for name, r in cases.items() if name.startswith("fast") and "readable" not in name
                 and "fault" not in name} if label == "healthy" else {"fast": cases.get("fast tooth fault")})
        for name, exu_case in runs.items():
            if exu_case is None:
                continue
            ratio = exu_case["process_wall_s"] / c["process_wall_s"]
            worst, _ = compare_lines(exu_case["lines"], c["lines"])
            # the acceptance: at most 1.0 times the compiled model (the goal 0.8)
            print(f"    Exudyn {name} / compiled: {ratio:.2f} of its whole-process time "
                  f"({'PASS' if ratio <= 1.0 else 'FAIL'}: limit 1.0, goal 0.8); line tables within {worst:.2f} dB")
            figures[f"compiled_ratio_{label}_{name}"] = ratio
            figures[f"compiled_lines_db_{label}_{name}"] = worst
    if fast is not None and args.pairs > 0:
        status |= compiled_pairs(args, figures)
    if fast is not None and "fast tooth fault" in cases:
        ratio = cases["fast tooth fault"]["process_wall_s"] / fast["process_wall_s"]
        print(f"  tooth fault / healthy (Exudyn fast, whole process): {ratio:.2f} ({'PASS' if ratio <= 1.3 else 'FAIL'}: "
              f"limit 1.3)")
        figures["fault_ratio"] = ratio
    figures["compiled"] = compiled
    return status


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def compiled_pairs(args, figures) -> int:
    """``--pairs N``: the default's full case and the compiled RK4, each a whole process, in turn N times; the
    ratio of each pair (wall, and user + system CPU, which another job on the machine moves less), their
    median and spread. On a shared machine one pair can land on a busy moment and the other not: the median
    of interleaved pairs is the figure to quote."""
    import statistics
    h, step = args.compiled_step, args.step or DEFAULT_STEPS["fast"]
    walls, cpus = [], []
    for _ in range(args.pairs):
        cpu = _children_cpu_s()
        a = exudyn_case(protocol_dict(args.settle, args.record, step, "fast"))
        a_cpu, cpu = _children_cpu_s() - cpu, _children_cpu_s()
        b = compiled_case(args.settle, args.record, h)
        b_cpu = _children_cpu_s() - cpu
        walls.append(a["process_wall_s"] / b["process_wall_s"])
        cpus.append(a_cpu / b_cpu)
        print(f"    pair {len(walls)}: Exudyn fast {a['process_wall_s']:.2f} s ({a_cpu:.2f} s CPU), compiled "
              f"{b['process_wall_s']:.2f} s ({b_cpu:.2f} s CPU): {walls[-1]:.3f} of its wall, {cpus[-1]:.3f} of its CPU")
    wall, cpu = statistics.median(walls), statistics.median(cpus)
    print(f"  Exudyn fast / compiled over {len(walls)} interleaved pairs: wall median {wall:.3f} "
          f"(min {min(walls):.3f}, max {max(walls):.3f}), CPU median {cpu:.3f} (min {min(cpus):.3f}, "
          f"max {max(cpus):.3f}) ({'PASS' if wall <= 1.0 else 'FAIL'}: limit 1.0, goal 0.8)")
    figures["compiled_pairs"] = {"wall_ratios": walls, "cpu_ratios": cpus, "wall_median": wall, "cpu_median": cpu}
    return 0


def scipy_comparison(args, profiles, cases, simulated, figures) -> int:
    from coupling.presets import get_preset
    from coupling.protocol import RunProtocol
    sys.path.insert(0, HERE)
    import scipy_reference
    settle = args.settle if args.compare_settle is None else args.compare_settle
    record = args.record if args.compare_record is None else args.compare_record
    profile = "fast" if "fast" in profiles else profiles[0]
    step = args.step or DEFAULT_STEPS[profile]
    print(f"scipy solve_ivp ({args.scipy_method}, rtol {scipy_reference.DEFAULT_RTOL:g}) against Exudyn {profile} on "
          f"{settle:g} s settle + {record:g} s record:")
    if (settle, record) == (args.settle, args.record) and profile in cases:
        exu_short = cases[profile]   # the same case: compare with the run timed above
    else:
        exu_short = exudyn_case(protocol_dict(settle, record, step, profile))
    protocol = RunProtocol(settle_time=settle, record_time=record, resolution=1.0 / record)
    sp = scipy_reference.solve(get_preset("daneshi_far_2012"), protocol, method=args.scipy_method)
    if not sp["success"]:
        print(f"  scipy failed: {sp['message']}")
        return 1
    sp_lines = [[line.signal, line.name, line.level_db] for line in sp["lines"]]
    worst, rows = compare_lines(sp_lines, exu_short["lines"])
    for signal, name, a, b in rows:
        print(f"    {signal:8s} {name:8s} scipy {a:8.2f} dB  Exudyn {b:8.2f} dB  diff {a - b:+6.2f}")
    ok = worst <= LINE_TOLERANCE_DB
    short_sim = settle + record
    per_sim = sp["wall_s"] / short_sim
    scaled = per_sim * simulated   # = the measured wall time when the comparison case is the benchmark's own
    print(f"  line tables agree within {worst:.2f} dB: {'PASS' if ok else 'FAIL'} (limit {LINE_TOLERANCE_DB:g} dB); "
          f"mean torque scipy {sp['mean_torque_Nm']:.5f} vs Exudyn {exu_short['mean_torque_Nm']:.5f} N m")
    print(f"  scipy: {sp['wall_s']:.1f} s for {short_sim:g} s simulated ({sp['nfev']} rhs calls, {sp['njev']} Jacobians) "
          f"= {per_sim:.1f} s per simulated s" + ("" if short_sim == simulated else
                                                   f"; scaled to {simulated:g} s: {scaled:.0f} s"))
    for p, r in cases.items():
        print(f"  speed ratio scipy / Exudyn {p}: {scaled / r['process_wall_s']:.1f}x (whole process), "
              f"{scaled / r['run_wall_s']:.1f}x (run only)")
    figures["scipy"] = {"method": args.scipy_method, "compare_case_s": [settle, record], "wall_s": sp["wall_s"],
                        "per_simulated_s": per_sim, "scaled_wall_s": scaled, "nfev": sp["nfev"],
                        "worst_line_diff_db": worst, "exudyn_compare_case": exu_short}
    return 0 if ok else 1


def tables(args, figures) -> None:
    quick = args.quick
    settle, record = (0.05, 0.2) if quick else (0.1, 0.5)
    step = DEFAULT_STEPS["fast"]
    print(f"cost per step against the number of planets (fast profile, h={step:g}, {settle + record:g} s simulated):")
    rows = []
    for planets in (3, 4, 6):
        r = exudyn_case(protocol_dict(settle, record, step, "fast", flux_equations=args.flux_equations), planets=planets)
        rows.append((planets, r))
        print(f"  {planets} planets: {1e6 * r['solve_wall_s'] / r['steps']:6.1f} µs/step, "
              f"Newton {r['newton_iterations'] / r['steps']:.2f}/step, "
              f"{(r['solve_wall_s'] / r['steps']) / (rows[0][1]['solve_wall_s'] / rows[0][1]['steps']):.2f}x the 3-planet cost")
    figures["planets"] = {p: r for p, r in rows}
    stage_table(args, figures)
    durations = (0.25, 0.5, 1.0) if quick else (0.5, 1.0, 2.0)
    print(f"cost against simulated time (fast profile, h={step:g}, settle 0):")
    rows = []
    for d in durations:
        r = exudyn_case(protocol_dict(0.0, d, step, "fast", flux_equations=args.flux_equations))
        rows.append((d, r))
        print(f"  {d:5.2f} s simulated: solve {r['solve_wall_s']:6.2f} s = {r['solve_wall_s'] / d:5.2f} s per simulated s, "
              f"{1e6 * r['solve_wall_s'] / r['steps']:6.1f} µs/step")
    figures["durations"] = {d: r for d, r in rows}


def stage_table(args, figures) -> None:
    """µs per step for the GRC chain cut after 1, 2 and 3 stages (fast profile, short runs): the cost should
    grow about linearly with the number of stages (one mesh connector per stage)."""
    settle, record = (0.05, 0.2) if args.quick else (0.1, 0.5)
    step = 2e-5  # the chain cut after two stages puts f_m2 at 720 Hz: 10 harmonics at 4 steps need <= 3.5e-5 s
    print(f"cost per step against the number of stages (GRC 750 kW chain cut after 1, 2, 3 stages, fast profile, "
          f"flux equations {args.flux_equations}, h={step:g}, {settle + record:g} s simulated):")
    rows = []
    for stages in (1, 2, 3):
        r = exudyn_case(protocol_dict(settle, record, step, "fast", flux_equations=args.flux_equations), stages=stages)
        rows.append((stages, r))
        per_step = 1e6 * r["solve_wall_s"] / r["steps"]
        first = 1e6 * rows[0][1]["solve_wall_s"] / rows[0][1]["steps"]
        print(f"  {stages} stage{'s' if stages > 1 else ' '}: {per_step:6.1f} µs/step, "
              f"Newton {r['newton_iterations'] / r['steps']:.2f}/step, {per_step / first:.2f}x the 1-stage cost")
    figures["stages"] = {n: r for n, r in rows}


if __name__ == "__main__":
    sys.exit(main())
