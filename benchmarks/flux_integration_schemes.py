"""How Exudyn's generalized-α integrates a first-order equation in each form the fluxes can take: the amplitude
error of the forced steady state of y' = λ y + cos(ω t) [dB, against the exact 1 / |jω − λ|] at the default step
4e-5 s, at the mesh frequency of the paper's stage and its harmonics (597.3, 1194.6, 1792 Hz).

* ``ode1``: y an ODE1 coordinate (the separate flux equations): Exudyn integrates it by the trapezoidal rule,
  whatever ρ∞ (the numbers equal the trapezoidal rule's, 20 log10(x / tan x), x = ω h / 2);
* ``velocity``: y the velocity of an ODE2 node of mass 1 (the kernel form's fluxes): damped by ρ∞ < 1;
* ``massless position``: y the position of an ODE2 node of mass 0, the equation as 'damping' 0 = λ y − ẏ + u
  (Exudyn cannot compute its initial acceleration, so it starts from zero; the study is of the steady state).

docs/model.md section 12.5 quotes the 1792 Hz column. Takes a few seconds.

    python benchmarks/flux_integration_schemes.py
"""
from __future__ import annotations

import math

import numpy as np

STEP = 4e-5
FREQUENCIES = (597.3, 1194.6, 1792.0)  # f_m, 2 f_m, 3 f_m of the paper's stage [Hz]
FORMS = (("ode1", 0.3), ("ode1", 1.0), ("velocity", 0.3), ("velocity", 0.7), ("velocity", 1.0),
         ("massless position", 0.3), ("massless position", 0.7))


def forced_amplitude_error(form: str, radius: float, rate: float, frequency: float, steps: int = 4000) -> float:
    """20 log10 of the integrated steady-state amplitude over the exact one [dB], y' = rate·y + cos(2π f t)."""
    import exudyn as exu
    from exudyn.itemInterface import NodeGenericODE1, NodeGenericODE2, ObjectGenericODE1, ObjectGenericODE2
    omega = 2.0 * math.pi * frequency
    mbs = exu.SystemContainer().AddSystem()
    if form == "ode1":
        node = mbs.AddNode(NodeGenericODE1(referenceCoordinates=[0.0], initialCoordinates=[0.0],
                                           numberOfODE1Coordinates=1))
        mbs.AddObject(ObjectGenericODE1(nodeNumbers=[node],
                                        rhsUserFunction=lambda mbs, t, i, q: [rate * q[0] + math.cos(omega * t)]))
        read = lambda: mbs.systemData.GetODE1Coordinates()[0]  # noqa: E731
    elif form == "velocity":
        node = mbs.AddNode(NodeGenericODE2(referenceCoordinates=[0.0], initialCoordinates=[0.0],
                                           initialCoordinates_t=[0.0], numberOfODE2Coordinates=1))
        mbs.AddObject(ObjectGenericODE2(nodeNumbers=[node], massMatrix=[[1.0]], dampingMatrix=[[-rate]],
                                        stiffnessMatrix=[[0.0]],
                                        forceUserFunction=lambda mbs, t, i, q, v: [math.cos(omega * t)]))
        read = lambda: mbs.systemData.GetODE2Coordinates_t()[0]  # noqa: E731
    else:
        node = mbs.AddNode(NodeGenericODE2(referenceCoordinates=[0.0], initialCoordinates=[0.0],
                                           initialCoordinates_t=[1.0], numberOfODE2Coordinates=1))
        mbs.AddObject(ObjectGenericODE2(nodeNumbers=[node], massMatrix=[[0.0]], dampingMatrix=[[1.0]],
                                        stiffnessMatrix=[[-rate]],
                                        forceUserFunction=lambda mbs, t, i, q, v: [math.cos(omega * t)]))
        read = lambda: mbs.systemData.GetODE2Coordinates()[0]  # noqa: E731
    history = []
    # the pre-step sees the state of the step just finished (its time stamp is not used: the fit is of amplitude)
    mbs.SetPreStepUserFunction(lambda mbs, t: history.append(read()) or True)
    mbs.Assemble()
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.numberOfSteps, ti.endTime = steps, steps * STEP
    ti.generalizedAlpha.spectralRadius = radius
    ti.generalizedAlpha.computeInitialAccelerations = form != "massless position"
    ti.verboseMode = 0
    ss.solution.file.write = False
    ss.linearSolver.solverType = exu.LinearSolverType.EXUdense
    printing = exu.config.printToConsole
    exu.config.printToConsole = False
    try:
        exu.SolveDynamic(mbs, ss, solverType=exu.DynamicSolverType.GeneralizedAlpha, showHints=False)
    finally:
        exu.config.printToConsole = printing
    y = np.array(history[len(history) // 2:])  # the second half: the start's transient has decayed
    k = np.arange(len(y))
    fit = np.linalg.lstsq(np.c_[np.cos(omega * STEP * k), np.sin(omega * STEP * k), np.ones(len(y))], y, rcond=None)[0]
    return 20.0 * math.log10(math.hypot(fit[0], fit[1]) * abs(1j * omega - rate))


def main() -> int:
    for rate in (-30.0, -1000.0):
        print(f"λ = {rate:g} 1/s, h = {STEP:g} s: amplitude error [dB] at " + ", ".join(f"{f:g}" for f in FREQUENCIES)
              + " Hz")
        for form, radius in FORMS:
            errors = [forced_amplitude_error(form, radius, rate, f) for f in FREQUENCIES]
            print(f"  {form:18s} ρ∞ {radius:.1f}: " + "  ".join(f"{e:+.3f}" for e in errors), flush=True)
    x = math.pi * FREQUENCIES[-1] * STEP
    print(f"trapezoidal rule at {FREQUENCIES[-1]:g} Hz, 20 log10(x / tan x): {20 * math.log10(x / math.tan(x)):+.3f} dB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
