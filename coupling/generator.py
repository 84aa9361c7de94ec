"""The abc-frame induction generator as an Exudyn subsystem on a user's rotor body (SPEC.md sections 4-5).

:func:`add_generator` adds to the caller's ``mbs``:

* a NodeGenericODE1 with the six flux linkages ψ [Wb] and an ObjectGenericODE1 whose rhs user
  function is dψ/dt = v_s(t) − R L(θ)⁻¹ψ (eq. (6)), so the fluxes are integrated by the same
  solver, in the same step, as the bodies (monolithic coupling, no lag);
* a MarkerNodeCoordinate on the rotor's rotation coordinate and a LoadCoordinate whose user
  function applies T_em of eq. (9) to it (positive = motoring = in the +rotation sense);
* SensorUserFunction sensors for the currents, the torque and the powers (stored in memory).

Both user functions read the rotor angle (θ = P·θ_mech) and the fluxes of the current
iterate with ``mbs.GetNodeOutput``; the cross-coupling is not in the solver's Jacobian (it is
weak for this machine: modified Newton converges in a few iterations).

With ``flux_equations='matrix'`` the same eq. (6) is held as dψ/dt = A(θ)ψ + b(t) in the object's
system matrix and rhs vector, updated once per step by :attr:`GeneratorItems.pre_step` (no Python call
inside Newton; the drive train's fast path). With ``torque_load=False`` the caller applies
:attr:`GeneratorItems.torque` itself, inside a force function it already has on the rotor.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from electrical.grid import voltage_function
from electrical.machine import MachineKernel, check_positive_definite, inverse_inductance_parts
from electrical.parameters import GeneratorParameters, GridParameters
from mbs_models.validation import ParameterError, require_choice, require_finite

_COORDS = exu.OutputVariableType.Coordinates
_COORDS_T = exu.OutputVariableType.Coordinates_t
FLUX_EQUATIONS = ("user_function", "matrix")
STEPS_PER_PERIOD_MIN = 20   # fewer steps per period of the fastest supply component cannot resolve the currents


@dataclass(frozen=True)
class GeneratorItems:
    """Indices of what :func:`add_generator` put into ``mbs``.

    flux_node : NodeGenericODE1 of [ψ_sa, ψ_sb, ψ_sc, ψ_ra, ψ_rb, ψ_rc] [Wb]
    flux_object : ObjectGenericODE1 carrying eq. (6)
    rotor_marker : MarkerNodeCoordinate on the rotor coordinate
    torque_load : LoadCoordinate applying T_em [N·m] to the rotor coordinate; None when the caller
        applies :attr:`torque` itself (``add_generator(..., torque_load=False)``)
    current_sensor : SensorUserFunction, [i_sa, i_sb, i_sc, i_ra, i_rb, i_rc] [A]
    torque_sensor : SensorUserFunction, [T_em] [N·m], > 0 motoring
    power_sensor : SensorUserFunction, [p_grid, p_mech, p_cu] [W]: p_grid = −Σ v_k i_sk is the
        instantaneous power into the grid (> 0 generating), p_mech = T_em·ω_mech (> 0 when the
        machine drives the rotor), p_cu = Σ R i² (copper losses). In steady state
        −p_grid = p_mech + p_cu.
    rotor_node, rotor_coordinate : the rotor coordinate the machine acts on
    flux_rates : f(t, θ_mech, ψ) -> dψ/dt, the model behind ``flux_object`` (used by
        :func:`initialize_flux_rates`)
    torque : f(t, q) -> T_em [N·m] at time t [s] for the rotor coordinate value q [rad] (the deviation
        when a reference speed is set), with the fluxes of the solver's current iterate: what the
        LoadCoordinate applies, for a caller that adds it inside its own force function
    pre_step : f(mbs, t) to call from the PreStepUserFunction with ``flux_equations='matrix'`` (it sets
        the flux equations' matrix and voltage for the step that ends at t [s]); None otherwise
    """

    flux_node: int
    flux_object: int
    rotor_marker: int
    torque_load: int | None
    current_sensor: int | None
    torque_sensor: int | None
    power_sensor: int | None
    rotor_node: int
    rotor_coordinate: int
    flux_rates: Callable = field(default=None, repr=False, compare=False)
    torque: Callable = field(default=None, repr=False, compare=False)
    pre_step: Callable | None = field(default=None, repr=False, compare=False)


def check_time_step(generator: GeneratorParameters, grid: GridParameters, time_step: float,
                    path: str = "time_step") -> float:
    """Refuse a solver step [s] that is not > 0 and finite, or too coarse to resolve the supply:
    at least 20 steps per period of its highest component (the fundamental or a harmonic)."""
    time_step = require_finite(path, time_step)
    if time_step <= 0.0:
        raise ParameterError(path, time_step, "the time step must be > 0")
    highest = grid.frequency * max([1] + [h.order for h in grid.harmonics if h.amplitude != 0.0])
    limit = 1.0 / (STEPS_PER_PERIOD_MIN * highest)
    if time_step > limit:
        raise ParameterError(path, time_step, f"too coarse for the {highest:g} Hz supply component: needs at least "
                                              f"{STEPS_PER_PERIOD_MIN} steps per period, i.e. a step <= {limit:.4g} s")
    return time_step


def add_generator(mbs: exu.MainSystem, generator: GeneratorParameters, grid: GridParameters, rotor_node: int,
                  rotor_coordinate: int = 0, initial_fluxes=None, time_step: float | None = None,
                  sensors: bool = True, name: str = "generator",
                  rotor_reference_speed: float = 0.0, torque_load: bool = True,
                  flux_equations: str = "user_function") -> GeneratorItems:
    """Add the abc-frame induction machine of SPEC.md section 4 to ``mbs``, acting on a rotor coordinate.

    Parameters
    ----------
    mbs : the user's MainSystem (items are added; nothing else is changed)
    generator, grid : machine and supply parameters (pole pairs P from ``generator``)
    rotor_node, rotor_coordinate : the node and coordinate index of the rotor's rotation angle
        θ_mech [rad] (Node1D coordinate 0 for ObjectRotationalMass1D, NodeRigidBody2D coordinate 2,
        ...). The electrical angle is θ = P (reference + displacement) of that coordinate.
    initial_fluxes : six flux linkages [Wb] at the start (e.g. from
        :func:`electrical.steady_state.initial_fluxes`); zero (machine de-energised) if None
    time_step : if given, the solver step [s] is checked with :func:`check_time_step`
    sensors : add the current, torque and power sensors (storeInternal, no files)
    rotor_reference_speed : Ω [rad/s] when the rotor coordinate holds the deviation q from a rigid
        motion (as a stage built with ``reference_motion=True`` does): θ_mech = q + Ω t, speed q̇ + Ω
    torque_load : add the LoadCoordinate that applies T_em; False when the caller applies
        :attr:`GeneratorItems.torque` inside a force function of its own
    flux_equations : how eq. (6) reaches the solver.
        'user_function' (default): the ObjectGenericODE1's Python rhs user function evaluates
        v(t) − R L(θ)⁻¹ψ with the rotor angle of the current Newton iterate. The readable path, and the one
        to copy for another electrical model. Exudyn differentiates it numerically: about ten Python
        calls per step with a Jacobian per step.
        'matrix': the same equation written as dψ/dt = A(θ) ψ + b(t), A = −R L(θ)⁻¹ from
        :func:`electrical.machine.inverse_inductance_parts` and b = [v_s(t), 0, 0, 0], held in the object's
        systemMatrix and rhsVector, which :attr:`GeneratorItems.pre_step` sets for the end of each step
        (t [s] of Exudyn's pre-step function) at the rotor angle extrapolated from the start of the step,
        θ(t_n) + h θ̇(t_n). No Python call inside Newton; the angle's error is h²θ̈/2 (≈ 1e-10 rad in the
        paper's case), far below what the line table resolves (tests/test_generator_exudyn.py compares
        both). Needs ``time_step``, and the caller must call ``pre_step(mbs, t)`` from its
        PreStepUserFunction.

    The rotor's inertia and friction are *not* added: they belong to the user's body.
    After ``mbs.Assemble()``, call :func:`initialize_flux_rates` before an implicit solve
    (see there why).
    """
    check_positive_definite(generator)
    require_choice("flux_equations", flux_equations, FLUX_EQUATIONS)
    if flux_equations == "matrix" and time_step is None:
        raise ParameterError("time_step", None, "flux_equations = 'matrix' extrapolates the rotor angle over "
                                                "one step, so it needs the solver step")
    if time_step is not None:
        check_time_step(generator, grid, time_step)
    if isinstance(rotor_node, bool) or not isinstance(rotor_node, (int, exu.NodeIndex)):
        raise ParameterError("rotor_node", rotor_node, "must be an Exudyn node index")
    rotor_node = int(rotor_node)
    if not 0 <= rotor_node < mbs.systemData.NumberOfNodes():
        raise ParameterError("rotor_node", rotor_node, f"no such node in mbs (it has {mbs.systemData.NumberOfNodes()})")
    reference = np.atleast_1d(mbs.GetNodeParameter(rotor_node, "referenceCoordinates"))
    if isinstance(rotor_coordinate, bool) or not isinstance(rotor_coordinate, int) \
            or not 0 <= rotor_coordinate < len(reference):
        raise ParameterError("rotor_coordinate", rotor_coordinate,
                             f"must be a coordinate index of node {rotor_node} (0 .. {len(reference) - 1})")
    if initial_fluxes is None:
        initial_fluxes = np.zeros(6)
    initial_fluxes = np.asarray(initial_fluxes, dtype=float)
    if initial_fluxes.shape != (6,) or not np.all(np.isfinite(initial_fluxes)):
        raise ParameterError("initial_fluxes", initial_fluxes, "needs six finite flux linkages [Wb]")

    kernel = MachineKernel(generator)
    voltage = voltage_function(grid)
    pole_pairs = float(generator.pole_pairs)
    theta_ref = pole_pairs * float(reference[rotor_coordinate])
    rs, rr = generator.stator_resistance, generator.rotor_resistance
    k_currents, k_torque = kernel.currents, kernel.torque
    node_output = mbs.GetNodeOutput
    # A 1-coordinate node returns a float, others an array: choose the reader once, here.
    scalar_rotor = np.ndim(mbs.GetNodeOutput(rotor_node, _COORDS, configuration=exu.ConfigurationType.Reference)) == 0

    flux_node = int(mbs.AddNode(eii.NodeGenericODE1(
        name=f"{name}_fluxes", referenceCoordinates=[0.0] * 6, initialCoordinates=initial_fluxes.tolist(),
        numberOfODE1Coordinates=6)))
    rc = rotor_coordinate

    omega_ref = require_finite("rotor_reference_speed", rotor_reference_speed)
    p_omega_ref = pole_pairs * omega_ref
    if scalar_rotor:
        def rotor_angle(t: float) -> float:
            return theta_ref + pole_pairs * node_output(rotor_node, _COORDS) + p_omega_ref * t

        def rotor_speed() -> float:
            return node_output(rotor_node, _COORDS_T) + omega_ref
    else:
        def rotor_angle(t: float) -> float:
            return theta_ref + pole_pairs * float(node_output(rotor_node, _COORDS)[rc]) + p_omega_ref * t

        def rotor_speed() -> float:
            return float(node_output(rotor_node, _COORDS_T)[rc]) + omega_ref

    def flux_rhs(mbs_, t, item_number, q):
        # Called every Newton iteration: scalars only; the angle is the solver's current iterate.
        theta = rotor_angle(t)
        psa, psb, psc, pra, prb, prc = q     # Exudyn passes q as a list of floats: fast scalar arithmetic
        isa, isb, isc, ira, irb, irc = k_currents(theta, psa, psb, psc, pra, prb, prc)
        va, vb, vc = voltage(t)
        return [va - rs * isa, vb - rs * isb, vc - rs * isc, -rr * ira, -rr * irb, -rr * irc]

    pre_step = None
    if flux_equations == "user_function":
        flux_object = int(mbs.AddObject(eii.ObjectGenericODE1(
            name=f"{name}_flux_equations", nodeNumbers=[flux_node], rhsUserFunction=flux_rhs)))
    else:
        g0, gc, gs = inverse_inductance_parts(generator)
        resistance = np.repeat([rs, rr], 3)[:, None]
        a0, ac, a_s = -resistance * g0, -resistance * gc, -resistance * gs
        cos, sin = math.cos, math.sin
        h = float(time_step)
        theta_start = pole_pairs * (float(reference[rc]) + float(np.atleast_1d(
            mbs.GetNodeParameter(rotor_node, "initialCoordinates"))[rc]))

        def rhs_vector(t: float) -> list[float]:
            va, vb, vc = voltage(t)
            return [va, vb, vc, 0.0, 0.0, 0.0]

        flux_object = int(mbs.AddObject(eii.ObjectGenericODE1(
            name=f"{name}_flux_equations", nodeNumbers=[flux_node],
            systemMatrix=a0 + cos(theta_start) * ac + sin(theta_start) * a_s, rhsVector=rhs_vector(0.0))))
        set_parameter = mbs.SetObjectParameter

        def pre_step(mbs_, t: float) -> None:
            # Called with the state at the start of the step and t its end: extrapolate the angle to t.
            theta = rotor_angle(t - h) + pole_pairs * h * (rotor_speed())
            set_parameter(flux_object, "systemMatrix", a0 + cos(theta) * ac + sin(theta) * a_s)
            set_parameter(flux_object, "rhsVector", rhs_vector(t))

    rotor_marker = int(mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=rotor_node, coordinate=rc)))

    def torque_load_function(mbs_, t, load):
        theta = rotor_angle(t)
        # tolist(): GetNodeOutput gives a numpy array, and arithmetic on numpy scalars is ~4x slower
        # than on floats (kernel.currents: 6.1 vs 1.7 µs).
        psa, psb, psc, pra, prb, prc = node_output(flux_node, _COORDS).tolist()
        # Recomputed, not cached from flux_rhs: checking that the cached state is current needs the
        # same two reads (≈ 4 µs) that dominate this function; the torque itself costs 0.5 µs.
        return k_torque(theta, psa, psb, psc, pra, prb, prc)

    load = None
    if torque_load:
        load = int(mbs.AddLoad(eii.LoadCoordinate(name=f"{name}_torque", markerNumber=rotor_marker,
                                                    loadUserFunction=torque_load_function)))

    def torque(t: float, q: float) -> float:
        # q is the caller's current iterate of the rotor coordinate: no read of the rotor node needed
        psa, psb, psc, pra, prb, prc = node_output(flux_node, _COORDS).tolist()
        return k_torque(theta_ref + pole_pairs * q + p_omega_ref * t, psa, psb, psc, pra, prb, prc)

    current_sensor = torque_sensor = power_sensor = None
    if sensors:
        def state(mbs_, t):
            return rotor_angle(t), node_output(flux_node, _COORDS).tolist()

        def sense_currents(mbs_, t, sensor_numbers, factors, configuration):
            theta, psi = state(mbs_, t)
            return list(k_currents(theta, *psi))

        def sense_torque(mbs_, t, sensor_numbers, factors, configuration):
            theta, psi = state(mbs_, t)
            return [k_torque(theta, *psi)]

        def sense_power(mbs_, t, sensor_numbers, factors, configuration):
            theta, psi = state(mbs_, t)
            isa, isb, isc, ira, irb, irc = k_currents(theta, *psi)
            va, vb, vc = voltage(t)
            speed = rotor_speed()
            p_cu = rs * (isa * isa + isb * isb + isc * isc) + rr * (ira * ira + irb * irb + irc * irc)
            return [-(va * isa + vb * isb + vc * isc), k_torque(theta, *psi) * speed, p_cu]

        def add_sensor(suffix, function):
            return int(mbs.AddSensor(eii.SensorUserFunction(
                name=f"{name}_{suffix}", sensorUserFunction=function, storeInternal=True, writeToFile=False)))

        current_sensor = add_sensor("currents", sense_currents)
        torque_sensor = add_sensor("torque", sense_torque)
        power_sensor = add_sensor("power", sense_power)

    def flux_rates(t: float, angle: float, psi) -> list[float]:
        theta = pole_pairs * (angle + omega_ref * t)
        return list(kernel.flux_derivative(theta, *voltage(t), *psi))

    return GeneratorItems(flux_node=flux_node, flux_object=flux_object, rotor_marker=rotor_marker,
                          torque_load=load, current_sensor=current_sensor, torque_sensor=torque_sensor,
                          power_sensor=power_sensor, rotor_node=rotor_node, rotor_coordinate=rc,
                          flux_rates=flux_rates, torque=torque, pre_step=pre_step)


def initialize_flux_rates(mbs: exu.MainSystem, items: GeneratorItems, start_time: float = 0.0) -> None:
    """Set the initial dψ/dt of the flux coordinates to eq. (6) at ``start_time`` [s]; call after
    ``mbs.Assemble()`` and before solving.

    Why: Exudyn's GeneralizedAlpha integrates ODE1 coordinates with the trapezoidal rule and
    starts them with a zero derivative (it computes initial accelerations for ODE2 only). That
    puts h/2·dψ/dt(0) (≈ 0.017 Wb at h = 1e-4 s, 326 V) into the first step: a run started
    from the steady state jumps by 5 % in torque and needs about a second to recover.
    """
    initial = exu.ConfigurationType.Initial
    angle = np.atleast_1d(mbs.GetNodeOutput(items.rotor_node, _COORDS, configuration=initial))[items.rotor_coordinate]
    reference = np.atleast_1d(mbs.GetNodeParameter(items.rotor_node, "referenceCoordinates"))[items.rotor_coordinate]
    psi = mbs.GetNodeOutput(items.flux_node, _COORDS, configuration=initial)
    rates = items.flux_rates(require_finite("start_time", start_time), float(reference + angle), psi)
    ode1_t = np.array(mbs.systemData.GetODE1Coordinates_t(configuration=initial))
    ode1_t[mbs.systemData.GetNodeLTGODE1(items.flux_node)] = rates
    mbs.systemData.SetODE1Coordinates_t(ode1_t.tolist(), configuration=initial)
