"""Micro-benchmark of the generator's hot paths (µs per call): ``python benchmarks/bench_electrical.py``.

Measures one evaluation of the electrical right-hand side (eq. (6)) and of the torque (eq. (9)):
the scalar kernel, the Exudyn user functions as the solver calls them (including the
``GetNodeOutput`` reads), the numpy reference (dense solve), and one solver step of a rotor
held at rated speed (GeneralizedAlpha, 1e-4 s).
"""
from __future__ import annotations

import argparse
import json
import time
import timeit

import exudyn as exu
import exudyn.itemInterface as eii

from coupling.generator import add_generator, initialize_flux_rates
from coupling.presets import get_preset
from electrical import machine
from electrical import steady_state as ss
from electrical.grid import voltage_function


def per_call_us(function, number: int) -> float:
    """Best of 5 repeats, µs per call."""
    return min(timeit.repeat(function, number=number, repeat=5)) / number * 1e6


def build(gen, grid, state):
    mbs = exu.SystemContainer().AddSystem()
    node = mbs.AddNode(eii.Node1D(referenceCoordinates=[0.0], initialVelocities=[state.speed]))
    mbs.AddObject(eii.ObjectRotationalMass1D(nodeNumber=node, inertia=gen.rotor_inertia))
    ground = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(eii.NodePointGround()), coordinate=0))
    rotor = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    mbs.AddObject(eii.ObjectConnectorCoordinate(markerNumbers=[ground, rotor], velocityLevel=True, offset=state.speed))
    items = add_generator(mbs, gen, grid, node, initial_fluxes=ss.initial_fluxes(gen, grid, state))
    mbs.Assemble()
    initialize_flux_rates(mbs, items)
    return mbs, items


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--number", type=int, default=20000, help="calls per repeat")
    parser.add_argument("--run-time", type=float, default=0.5, help="simulated seconds for the per-step figure")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    params = get_preset("daneshi_far_2012")
    gen, grid = params.generator, params.grid
    state = ss.speed_for_torque(gen, grid, gen.rated_torque)
    psi = ss.initial_fluxes(gen, grid, state)
    psi_list, theta = psi.tolist(), 0.37
    kernel = machine.MachineKernel(gen)
    voltage = voltage_function(grid)
    n = args.number
    results = {
        "kernel.currents": per_call_us(lambda: kernel.currents(theta, *psi_list), n),
        "kernel.torque": per_call_us(lambda: kernel.torque(theta, *psi_list), n),
        "kernel.flux_derivative+voltage": per_call_us(lambda: kernel.flux_derivative(theta, *voltage(0.01), *psi_list), n),
        "grid voltage_function": per_call_us(lambda: voltage(0.01), n),
        "numpy: L(θ) + linalg.solve": per_call_us(lambda: machine.currents_by_solve(gen, psi, theta), n // 10),
        "numpy: closed-form currents": per_call_us(lambda: machine.currents(gen, psi, theta), n // 10),
    }
    mbs, items = build(gen, grid, state)
    rhs = mbs.GetObject(items.flux_object)["rhsUserFunction"]["function"]
    load = mbs.GetLoad(items.torque_load)["loadUserFunction"]["function"]
    q = psi.tolist()   # the solver passes a list
    results["user function: flux rhs (Exudyn call)"] = per_call_us(lambda: rhs(mbs, 0.01, items.flux_object, q), n)
    results["user function: torque load (Exudyn call)"] = per_call_us(lambda: load(mbs, 0.01, 0.0), n)
    results["mbs.GetNodeOutput (one read)"] = per_call_us(
        lambda: mbs.GetNodeOutput(items.flux_node, exu.OutputVariableType.Coordinates), n)

    settings = exu.SimulationSettings()
    step = 1e-4
    settings.timeIntegration.numberOfSteps = int(round(args.run_time / step))
    settings.timeIntegration.endTime = args.run_time
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.generalizedAlpha.spectralRadius = 0.8
    settings.solution.file.write = False
    settings.solution.sensors.writePeriod = step
    start = time.perf_counter()
    mbs.SolveDynamic(settings, solverType=exu.DynamicSolverType.GeneralizedAlpha)
    wall = time.perf_counter() - start
    it = mbs.sys["dynamicSolver"].it
    steps = settings.timeIntegration.numberOfSteps
    results["solver step, rotor held at rated speed (GA, 1e-4 s)"] = wall / steps * 1e6
    results["Newton iterations per step"] = it.newtonStepsCount / steps
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for key, value in results.items():
            unit = "" if "iterations" in key else " µs"
            print(f"{key:55s} {value:8.2f}{unit}")
    return results


if __name__ == "__main__":
    main()
