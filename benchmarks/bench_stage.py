"""µs per simulated step of a planetary stage alone, for each fidelity and connector.

The paper's stage at rated load (constant drive torque on the carrier, constant reaction on the sun),
GeneralizedAlpha (spectral radius 0.6), fixed step 2.5e-5 s, Newton absolute tolerance 1e-4 (see
mbs_models.stage.default_simulation_settings), Fourier stiffness with 10 harmonics, transmission error on.
Reports wall time per step, Newton iterations per step and Jacobian updates; and refuses to report a case in
which the solver cut steps.

    python benchmarks/bench_stage.py [--steps 4000] [--json]

``--planar-split`` instead times the paper's whole drive-train run at full load (fast profile, each flux form),
torsional against planar, in interleaved rounds, and splits the planar step part by part: each Python function's
body replayed alone on recorded inputs; stand-ins for single parts (a second connector of zero stand-ins: one
more set of crossings into Python; the rigid bearings as 1e12 N/m springs, i.e. no constraints; the sparse LU
with its pattern reused, and Exudyn's default EXUdense, which inverts, instead of the dense LU; a stage whose
supports are all rigid built unreduced, its rigid supports as constraints, instead of in minimal coordinates
(mbs_models.planar.planar_model; every stand-in runs unreduced); the elastic bearings as Exudyn spring-damper connectors instead of in the
mesh kernel, and those connectors with a force and a deflection sensor each, as planar runs had them before);
Exudyn's own solver timers (factorization, residuals, constraints) for both fidelities; and the planar run as it was before
T_em went into its kernel and the LU replaced the inverse ('as before'), in the same rounds.

    python benchmarks/bench_stage.py --planar-split [--seconds 0.3] [--rounds 3] [--json] [--config FILE]
        [--variants "as before: T_em a load and EXUdense,..."]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import exudyn as exu
from exudyn.itemInterface import LoadCoordinate

from coupling.presets import get_preset
from mbs_models.parameters import Bearing, StageSupports
from mbs_models.stage import add_planetary_stage, default_simulation_settings

STEP = 2.5e-5
CARRIER_SPEED = 2 * math.pi * 512 / 60
CARRIER_TORQUE = 79.5

CASES = {
    "torsional grouped, no mesh sensors": dict(fidelity="torsional", connector="grouped", mesh_sensors="none"),
    "torsional grouped, per-mesh sensors": dict(fidelity="torsional", connector="grouped", mesh_sensors="per_mesh"),
    "torsional grouped, grouped sensor": dict(fidelity="torsional", connector="grouped", mesh_sensors="grouped"),
    "torsional grouped, reference motion": dict(fidelity="torsional", connector="grouped", mesh_sensors="none",
                                                reference_motion=True),
    "torsional per_mesh connectors": dict(fidelity="torsional", connector="per_mesh", mesh_sensors="none"),
    "planar rigid bearings": dict(fidelity="planar", mesh_sensors="none"),
    "planar elastic bearings + ring": dict(fidelity="planar", mesh_sensors="none", bearings=True),
}


def bench(case: dict, steps: int) -> dict:
    gearbox = get_preset("daneshi_far_2012").gearbox
    case = dict(case)
    if case.pop("bearings", False):
        gearbox = dataclasses.replace(gearbox, supports=StageSupports(
            sun=Bearing(2e7, 200.0), carrier=Bearing(5e8, 500.0), planet=Bearing(3e8, 300.0),
            ring=Bearing(5e8, 500.0), ring_torsional_stiffness=1e7, ring_torsional_damping=50.0))
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    items = add_planetary_stage(mbs, gearbox, sun_extra_inertia=0.43, initial_carrier_speed=CARRIER_SPEED,
                                preload_carrier_torque=CARRIER_TORQUE, **case)
    rs, rr = gearbox.sun.base_radius, gearbox.ring.base_radius
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_carrier, load=CARRIER_TORQUE))
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_sun, load=-CARRIER_TORQUE * rs / (rs + rr)))
    mbs.Assemble()
    settings = default_simulation_settings(STEP, steps * STEP)
    start = time.perf_counter()
    mbs.SolveDynamic(settings)
    wall = time.perf_counter() - start
    it = mbs.sys["dynamicSolver"].it
    taken = it.currentStepIndex - 1
    if taken != steps:
        raise RuntimeError(f"the solver cut steps ({taken} instead of {steps}): the timing would mislead")
    return {"us_per_step": 1e6 * wall / steps, "newton_per_step": it.newtonStepsCount / steps,
            "jacobian_updates": it.newtonJacobiCount, "coordinates": mbs.systemData.ODE2Size()}




# ---------------------------------------------------------------------------
# Where a planar drive-train step goes: the paper's full-load run, planar against torsional, part by part
# ---------------------------------------------------------------------------

SPLIT_TIMERS = ("factorization", "ODE2RHS", "python", "jacobianODE2", "jacobianODE1", "jacobianAE", "AERHS",
                "reactionForces", "ODE1RHS", "newtonIncrement", "massMatrix", "writeSolution", "integrationFormula")


def _frozen(function, convert=None):
    """A stand-in with ``function``'s signature that returns its first result ever after (the Python crossing
    stays; the body is gone). ``convert`` turns the first result into what is handed back each call."""
    held = []

    def stand_in(*args):
        if not held:
            out = function(*args)
            held.append(convert(out) if convert else out)
        return held[0]
    return stand_in


def _object_function(mbs, number: int, key: str):
    value = mbs.GetObjectParameter(number, key)
    value = value.get("function") if isinstance(value, dict) else value
    return value if callable(value) else None


def _twin_connector(mbs, items) -> None:
    """A second connector on the mesh connector's nodes whose force and Jacobian functions return zeros through
    the same crossing (a list of the connector's size, a reused MatrixContainer): one more set of crossings."""
    import numpy as np
    from exudyn.itemInterface import ObjectGenericODE2
    connector = items.stage.mesh_connectors[0]
    nodes = [int(n) for n in mbs.GetObjectParameter(connector, "nodeNumbers")]
    size = sum(len(np.atleast_1d(mbs.GetNodeParameter(n, "referenceCoordinates"))) for n in nodes)
    zeros, matrix, container = [0.0] * size, np.zeros((size, size)), exu.MatrixContainer()

    def force(mbs_, t, item, q, q_t):
        return zeros

    def jacobian(mbs_, t, item, q, q_t, f_ode2, f_ode2_t):
        container.SetWithDenseMatrix(matrix, True)
        return container
    mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=np.zeros((size, size)), forceUserFunction=force,
                                    jacobianUserFunction=jacobian))


def _bearing_connector_sensors(model, mbs, items) -> dict:
    """A force and a deflection SensorObject on every elastic bearing connector, stored every step: how planar
    runs recorded their bearings before the series came from the node coordinates."""
    from exudyn.itemInterface import SensorObject
    return {member: tuple(tuple(int(mbs.AddSensor(SensorObject(objectNumber=c, outputVariableType=kind,
                                                               storeInternal=True, writeToFile=False)))
                                for kind in (exu.OutputVariableType.Force, exu.OutputVariableType.Displacement))
                          for c in connectors)
            for member, connectors in items.extra.get("bearing_connectors", {}).items()}


SPLIT_VARIANTS = {
    "full": None,
    "unreduced: rigid supports as constraints": "unreduced",
    "bearings as connectors": "connectors",
    "as before: bearing connectors and sensors": "sensed",
    "twin connector (zero stand-ins)": _twin_connector,
    "bearings 1e12 N/m springs": "springs",
    "sparse LU (pattern reused)": "sparse",
    "EXUdense (the inverse)": "inverse",
    "T_em as a load of its own": "load",
    "as before: T_em a load and EXUdense": "before",
}


def _split_run(fidelity: str, flux: str, seconds: float, variant: str, params=None) -> dict:
    """One run_drivetrain of the paper's preset at full load (fast profile, ``flux`` flux form) with one part
    switched to its stand-in (:data:`SPLIT_VARIANTS`); returns µs per step, Newton iterations and Jacobian
    updates per step, and Exudyn's solver timers per step [µs]."""
    import coupling.run as run_module
    from coupling.protocol import RunProtocol
    params = params or get_preset("daneshi_far_2012")
    change = SPLIT_VARIANTS[variant]
    if change == "springs":
        stiff = Bearing(1e12, 0.0)
        params = dataclasses.replace(params, gearbox=dataclasses.replace(params.gearbox, supports=StageSupports(
            sun=stiff, carrier=stiff, planet=stiff)))
    solve, settings, steady = run_module._solve, run_module.simulation_settings, run_module.check_steady_start
    planar_solver = run_module.planar_linear_solver
    timers: dict = {}

    def timed_settings(*args, **kwargs):
        ss = settings(*args, **kwargs)
        ss.show.computationTime = True  # Exudyn's solver timers (printed only with printToConsole)
        return ss

    def linear_solver(ss):  # the planar run's choice (coupling.run._solve), or the variant's
        if change == "sparse":
            ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
            ss.linearSolver.reuseAnalyzedPattern = True
        elif change in ("inverse", "before"):  # Exudyn's default solver, which planar runs used before the LU
            ss.linearSolver.solverType = exu.LinearSolverType.EXUdense
        else:
            planar_solver(ss)

    def patched_solve(mbs, protocol, items, watchdog, *args, **kwargs):
        if callable(change):
            change(mbs, items)
        out = solve(mbs, protocol, items, watchdog, *args, **kwargs)
        timer = mbs.sys["dynamicSolver"].timer
        timers.update({name: getattr(timer, name) for name in SPLIT_TIMERS + ("total",)})
        return out
    run_module._solve, run_module.simulation_settings = patched_solve, timed_settings
    run_module.planar_linear_solver = linear_solver
    if change not in (None, "unreduced"):  # a stand-in's run need not keep the operating point: its timing is what counts
        run_module.check_steady_start = lambda *args: None
    import mbs_models.stage as stage_module
    from mbs_models.stage_planetary import PlanetaryModel
    can_fuse, record_sensors = PlanetaryModel.can_fuse_output_torque, PlanetaryModel.add_record_sensors
    kernels_available = stage_module.planar_kernels_available
    if change in ("connectors", "sensed"):  # the elastic bearings as Exudyn spring-dampers, not in the kernel
        stage_module.planar_kernels_available = lambda *args: False
    if change == "sensed":  # and a force and a deflection sensor on each, stored every step (planar runs before)
        PlanetaryModel.add_record_sensors = _bearing_connector_sensors
    if change in ("load", "before"):  # T_em as the generator's LoadCoordinate, as planar runs had it before
        PlanetaryModel.can_fuse_output_torque = lambda self, items: items.fidelity == "torsional" and can_fuse(
            self, items)
    try:
        protocol = RunProtocol(settle_time=0.0, record_time=seconds, resolution=1.0 / seconds, solver_profile="fast",
                               flux_equations=flux)
        # only the full run is reduced to the rotations (a stage whose supports are all rigid): every stand-in
        # acts on the planar build, so it runs unreduced
        result = run_module.run_drivetrain(params, protocol, fidelity=fidelity, reduce_rigid_supports=change is None)
    finally:
        run_module._solve, run_module.simulation_settings, run_module.check_steady_start = solve, settings, steady
        run_module.planar_linear_solver = planar_solver
        PlanetaryModel.can_fuse_output_torque, PlanetaryModel.add_record_sensors = can_fuse, record_sensors
        stage_module.planar_kernels_available = kernels_available
    st = result.metadata["solver_statistics"]
    steps = st["steps"]
    return {"us_per_step": 1e6 * st["solve_wall_s"] / steps, "newton_per_step": st["newton_iterations"] / steps,
            "built": result.metadata.get("planar_model", {}).get("model", fidelity),
            "jacobians_per_step": st["jacobian_updates"] / steps,
            "timers_us_per_step": {k: 1e6 * v / steps for k, v in timers.items()}}


def _python_bodies(fidelity: str, flux: str, seconds: float, replay: int = 2000, params=None) -> dict:
    """µs per step of each Python function of the run alone: the mesh connector's force and Jacobian, the T_em
    load (separate form) and the pre-step. A run counts their calls and records their first ``replay`` inputs;
    afterwards each is called again on those inputs (best of 3): µs per call × calls per step. The crossing
    into Python (argument lists, the result's conversion) is not in it."""
    import coupling.run as run_module
    from coupling.protocol import RunProtocol
    solve = run_module._solve
    recorder = Recorder(replay)
    recording = recorder.wrap

    def patched_solve(mbs, protocol, items, watchdog, *args, **kwargs):
        connector = items.stage.mesh_connectors[0]
        for key, name in (("forceUserFunction", "mesh force"), ("jacobianUserFunction", "mesh Jacobian")):
            function = _object_function(mbs, connector, key)
            if function is not None:
                mbs.SetObjectParameter(connector, key, recording(name, function))
        load = items.generator.torque_load
        if load is not None:
            function = mbs.GetLoadParameter(load, "loadUserFunction")
            function = function.get("function") if isinstance(function, dict) else function
            if callable(function):
                mbs.SetLoadParameter(load, "loadUserFunction", recording("T_em load", function))
        watchdog.function = recording("pre-step", watchdog.function)
        return solve(mbs, protocol, items, watchdog, *args, **kwargs)
    run_module._solve = patched_solve
    try:
        protocol = RunProtocol(settle_time=0.0, record_time=seconds, resolution=1.0 / seconds, solver_profile="fast",
                               flux_equations=flux)
        result = run_module.run_drivetrain(params or get_preset("daneshi_far_2012"), protocol, fidelity=fidelity)
    finally:
        run_module._solve = solve
    return recorder.timed(result.metadata["solver_statistics"]["steps"])


class Recorder:
    """Wraps user functions (:meth:`wrap`) to count their calls and keep their first ``replay`` inputs; then
    :meth:`timed` calls each again on those inputs (best of 3 passes): the bodies alone, without the solver's
    crossing into Python around them."""

    def __init__(self, replay: int = 2000):
        self.replay, self.functions, self.calls, self.recorded = replay, {}, {}, {}

    def wrap(self, name: str, function):
        calls, recorded, replay = self.calls, self.recorded.setdefault(name, []), self.replay
        calls[name] = 0
        self.functions[name] = function

        def wrapper(*args):
            calls[name] += 1
            if len(recorded) < replay:
                recorded.append(args)
            return function(*args)
        return wrapper

    def timed(self, steps: int) -> dict:
        """{name: {us_per_call, calls_per_step, us_per_step}} over ``steps`` solver steps."""
        import math
        out = {}
        for name, function in self.functions.items():
            args_list = self.recorded[name]
            if not args_list:
                continue
            best = math.inf
            for _ in range(3):
                start = time.perf_counter()
                for args in args_list:
                    function(*args)
                best = min(best, (time.perf_counter() - start) / len(args_list))
            out[name] = {"us_per_call": 1e6 * best, "calls_per_step": self.calls[name] / steps,
                         "us_per_step": 1e6 * best * self.calls[name] / steps}
        return out


def planar_split(seconds: float = 0.3, rounds: int = 3, forms=("auto", "kernel"), variants=None,
                 params=None) -> dict:
    """µs per step of the paper's full-load run, torsional and planar, for each flux form, with each part of
    the planar run switched to a stand-in in turn (interleaved rounds; each case's best round, the least
    disturbed by other processes on a shared machine, with its timers; the median too): a part's cost is the
    full run minus the stand-in run. Exudyn's timers split the C++
    part (factorization, residuals, constraints)."""
    import statistics
    variants = list(variants or SPLIT_VARIANTS)
    cases = [(form, "torsional", "full") for form in forms] + [(form, "planar", v) for form in forms for v in variants]
    for form in forms:  # warm the kernels' cache and the imports
        _split_run("planar", form, 0.01, "full", params)
        _split_run("torsional", form, 0.01, "full", params)
    runs: dict = {case: [] for case in cases}
    for _ in range(rounds):
        for case in cases:
            runs[case].append(_split_run(case[1], case[0], seconds, case[2], params))
    out = {}
    for form in forms:
        out[form] = {"python bodies": {fidelity: _python_bodies(fidelity, form, seconds, params=params)
                                       for fidelity in ("torsional", "planar")}}
    for (form, fidelity, variant), rs in runs.items():  # the best round: the least disturbed by other processes
        best = min(rs, key=lambda r: r["us_per_step"])
        out.setdefault(form, {})[f"{fidelity} {variant}"] = dict(best, us_per_step_median=statistics.median(
            r["us_per_step"] for r in rs))
    return out


def print_planar_split(split: dict) -> None:
    for form, cases in split.items():
        cases = dict(cases)
        bodies = cases.pop("python bodies")
        tors, full = cases["torsional full"], cases["planar full"]
        print(f"flux equations '{form}': planar {full['us_per_step']:.1f} µs/step against torsional "
              f"{tors['us_per_step']:.1f} ({full['us_per_step'] / tors['us_per_step']:.2f}x)")
        if full.get("built") == "torsional":
            print("  planar full runs in minimal coordinates (all supports rigid); the stand-ins act on the unreduced "
                  "build: read their 'saved' against 'unreduced'")
        print(f"  {'case (best round)':<36} {'µs/step':>8} {'saved':>7} {'Newton':>7} {'Jac':>5} {'median':>7}")
        for name, r in cases.items():
            saved = full["us_per_step"] - r["us_per_step"] if name.startswith("planar") else float("nan")
            print(f"  {name:<36} {r['us_per_step']:8.1f} {saved:7.1f} {r['newton_per_step']:7.2f} "
                  f"{r['jacobians_per_step']:5.2f} {r['us_per_step_median']:7.1f}")
        for fidelity, parts in bodies.items():
            print(f"  {fidelity} Python bodies alone (replayed): " + ", ".join(
                f"{k} {v['us_per_step']:.1f} ({v['calls_per_step']:.2f} calls x {v['us_per_call']:.2f} µs)"
                for k, v in parts.items()))
        print(f"  Exudyn's timers, µs/step: {'timer':<18} {'torsional':>9} {'planar':>7} {'diff':>6}")
        for name in ("total",) + SPLIT_TIMERS:
            a, b = tors["timers_us_per_step"][name], full["timers_us_per_step"][name]
            print(f"  {'':<26} {name:<18} {a:9.1f} {b:7.1f} {b - a:6.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--planar-split", action="store_true",
                        help="the paper's drive-train run, planar against torsional, part by part (stand-ins)")
    parser.add_argument("--seconds", type=float, default=0.3, help="simulated time of each --planar-split run [s]")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of --planar-split")
    parser.add_argument("--config", help="--planar-split on this configuration file instead of the paper's preset")
    parser.add_argument("--variants",
                        help="--planar-split: only these stand-ins (comma-separated names; 'full' always)")
    args = parser.parse_args()
    if args.planar_split:
        params = None
        if args.config:
            from coupling.config import load_config
            params = load_config(args.config)
        variants = ["full"] + [v.strip() for v in args.variants.split(",") if v.strip()] if args.variants else None
        split = planar_split(args.seconds, args.rounds, variants=variants, params=params)
        print(json.dumps(split, indent=2)) if args.json else print_planar_split(split)
        return
    results = {name: bench(case, args.steps) for name, case in CASES.items()}
    if args.json:
        print(json.dumps(results, indent=2))
        return
    print(f"{'case':<40} {'µs/step':>8} {'Newton/step':>12} {'Jacobians':>10} {'ODE2':>5}")
    for name, r in results.items():
        print(f"{name:<40} {r['us_per_step']:>8.1f} {r['newton_per_step']:>12.2f} {r['jacobian_updates']:>10d} "
              f"{r['coordinates']:>5d}")


if __name__ == "__main__":
    main()
