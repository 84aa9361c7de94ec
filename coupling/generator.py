"""The abc-frame induction generator as an Exudyn subsystem on a user's rotor body (docs/model.md sections 4-5).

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
from electrical.machine_kernel import MachineSource
from electrical.parameters import GeneratorParameters, GridParameters
from mbs_models.validation import ParameterError, require_choice, require_finite

_COORDS = exu.OutputVariableType.Coordinates
_COORDS_T = exu.OutputVariableType.Coordinates_t
FLUX_EQUATIONS = ("user_function", "matrix", "kernel")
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
    rotor_voltage : the float64 array (3,) of the rotor phase voltages [V] that the flux equations read at every
        evaluation (``add_generator``'s, the same object; with 'kernel' a zero array when none was given);
        None for a short-circuited rotor
    flux_output : the output variable of ``flux_node`` that holds ψ: its Coordinates, or with
        ``flux_equations='kernel'`` its Coordinates_t (the fluxes are the velocities of an ODE2 node)
    flux_equations : the form that was built
    step_hook : with 'kernel': a one-element list the connector that carries the fluxes calls (its [0], when
        set, about every 300 steps with (mbs, t); False stops the run): where the run's watchdog goes
    flux_state : with 'kernel': None (ψ integrated as the solver's ODE2 velocities, damped by its ρ∞), or the
        state array of :func:`mbs_models.flux_trapezoid.new_state` that the run sets (ψ by the trapezoidal
        rule, the mechanics damped), read by the connector that carries the fluxes
    torque_description : T_em's constants as data, {"kind": "abc_machine", "pole_pairs": P, "kt": k_t [N·m/Wb²],
        "theta_ref": θ_ref [rad, electrical], "omega_ref": Ω [rad/s], "clarke": [k_α, k_β]}, with
        T_em = k_t (s_β (c r_α − s r_β) − s_α (s r_α + c r_β)), c, s of θ = θ_ref + P q + P Ω t and the Clarke
        rows s, r of the stator and rotor fluxes: what a generated kernel (mbs_models.kernels) needs to apply
        :attr:`torque` itself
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
    torque_description: dict | None = field(default=None, repr=False, compare=False)
    rotor_voltage: np.ndarray | None = field(default=None, repr=False, compare=False)
    flux_output: object = field(default=exu.OutputVariableType.Coordinates, repr=False, compare=False)
    flux_equations: str = "user_function"
    step_hook: list | None = field(default=None, repr=False, compare=False)
    flux_state: np.ndarray | None = field(default=None, repr=False, compare=False)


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
                  flux_equations: str = "user_function", rotor_state: list | None = None,
                  kernels: str | None = None, rotor_voltage: np.ndarray | None = None,
                  flux_state: np.ndarray | None = None) -> GeneratorItems:
    """Add the abc-frame induction machine of docs/model.md section 4 to ``mbs``, acting on a rotor coordinate.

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
    rotor_state : with 'matrix': a list [t, q, q_t] that the rotor's own force function fills at every call
        (``mbs_models.kernels.exudyn_force_function(record=...)``); the last call of a step is its converged
        state, so the pre-step takes the rotor angle and speed from it (q[rotor_coordinate]) instead of asking
        Exudyn (GetNodeOutput costs about 1 µs a read), and falls back to Exudyn when the record is not of
        the previous step's end
        'kernel': the fluxes are the velocities of a NodeGenericODE2 of six coordinates (its coordinates are
        their integrals and enter nothing) and eq. (6) is part of the stage's generated mesh kernel, with T_em
        and a full analytic Jacobian (:func:`mbs_models.stage.attach_flux_form`, which the caller must call
        with :attr:`GeneratorItems.torque_description`, the flux node and :attr:`GeneratorItems.rotor_voltage`;
        nothing is added here but the node). No pre-step, no ODE1 block, one Newton iteration per step.
    kernels : with 'matrix': None builds A(θ) with numpy and sets the voltage as the rhs vector; 'numba',
        'python' or 'auto' (or a ``rotor_state``) hold eq. (6) as one 7x7 system with a unit coordinate whose
        column is the voltage (:func:`flux_system_source`, a generated kernel: one SetObjectParameter per step)
    rotor_voltage : None (short-circuited rotor: the equations above exactly) or a numpy float64 array of shape (3,),
        the rotor phase voltages [v_ra, v_rb, v_rc] [V] at the rotor terminals (rotor's own winding). Every form
        reads it at every evaluation (the 'matrix' forms when the pre-step sets the step's voltages), never a copy:
        whoever writes into it changes the rotor voltage from then on (a sampled converter's zero-order hold);
        :attr:`GeneratorItems.rotor_voltage` is that array (with 'kernel' a zero array when None is given)
    flux_state : with 'kernel': :attr:`GeneratorItems.flux_state` (mbs_models.flux_trapezoid.new_state of the
        run's ρ∞: ψ by the trapezoidal rule), or None (ψ as ODE2 velocities)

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

    if rotor_voltage is not None and not (isinstance(rotor_voltage, np.ndarray) and rotor_voltage.dtype == np.float64
                                          and rotor_voltage.shape == (3,) and rotor_voltage.flags.c_contiguous):
        raise ParameterError("rotor_voltage", rotor_voltage, "must be None or a contiguous numpy float64 array of shape "
                                                             "(3,) (the rotor phase voltages [V], read in place)")
    if rotor_voltage is None and flux_equations == "kernel":
        rotor_voltage = np.zeros(3)  # the kernel takes the array at every call: zero, a short-circuited rotor
    kernel = MachineKernel(generator)
    voltage = voltage_function(grid)
    pole_pairs = float(generator.pole_pairs)
    theta_ref = pole_pairs * float(reference[rotor_coordinate])
    rs, rr = generator.stator_resistance, generator.rotor_resistance
    k_currents, k_torque = kernel.currents, kernel.torque
    node_output = mbs.GetNodeOutput
    # A 1-coordinate node returns a float, others an array: choose the reader once, here.
    scalar_rotor = np.ndim(mbs.GetNodeOutput(rotor_node, _COORDS, configuration=exu.ConfigurationType.Reference)) == 0

    in_kernel = flux_equations == "kernel"
    if in_kernel:  # ψ = ż: the node's velocities; its coordinates (the fluxes' integrals) enter nothing
        flux_node = int(mbs.AddNode(eii.NodeGenericODE2(
            name=f"{name}_fluxes", referenceCoordinates=[0.0] * 6, initialCoordinates=[0.0] * 6,
            initialCoordinates_t=initial_fluxes.tolist(), numberOfODE2Coordinates=6)))
    else:
        flux_node = int(mbs.AddNode(eii.NodeGenericODE1(
            name=f"{name}_fluxes", referenceCoordinates=[0.0] * 6, initialCoordinates=initial_fluxes.tolist(),
            numberOfODE1Coordinates=6)))
    flux_output = _COORDS_T if in_kernel else _COORDS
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
        if rotor_voltage is not None:
            vra, vrb, vrc = rotor_voltage.tolist()
            return [va - rs * isa, vb - rs * isb, vc - rs * isc, vra - rr * ira, vrb - rr * irb, vrc - rr * irc]
        return [va - rs * isa, vb - rs * isb, vc - rs * isc, -rr * ira, -rr * irb, -rr * irc]

    pre_step = None
    if in_kernel:
        flux_object = -1  # the stage's connector carries eq. (6) (mbs_models.stage.attach_flux_form)
    elif flux_equations == "user_function":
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
            if rotor_voltage is not None:
                return [va, vb, vc] + rotor_voltage.tolist()
            return [va, vb, vc, 0.0, 0.0, 0.0]

        set_parameter = mbs.SetObjectParameter  # called with an exu.ObjectIndex: Exudyn skips converting an int
        if rotor_state is None and kernels is None:
            flux_object = int(mbs.AddObject(eii.ObjectGenericODE1(
                name=f"{name}_flux_equations", nodeNumbers=[flux_node],
                systemMatrix=a0 + cos(theta_start) * ac + sin(theta_start) * a_s, rhsVector=rhs_vector(0.0))))
            flux_index = exu.ObjectIndex(flux_object)

            def pre_step(mbs_, t: float) -> None:
                # Called with the state at the start of the step and t its end: extrapolate the angle to t.
                theta = rotor_angle(t - h) + pole_pairs * h * (rotor_speed())
                set_parameter(flux_index, "systemMatrix", a0 + cos(theta) * ac + sin(theta) * a_s)
                set_parameter(flux_index, "rhsVector", rhs_vector(t))
        else:
            # The voltage rides in the matrix: a seventh coordinate u (its own node, u(0) = 1, du/dt = 0, which
            # the trapezoidal rule keeps exactly 1) and the column b(t) of A', so that d[ψ; u]/dt = A'[ψ; u]
            # is eq. (6) and one SetObjectParameter per step carries both the matrix and the voltage.
            unit_node = int(mbs.AddNode(eii.NodeGenericODE1(
                name=f"{name}_voltage_unit", referenceCoordinates=[0.0], initialCoordinates=[1.0],
                numberOfODE1Coordinates=1)))
            system = flux_system_function(a0, ac, a_s, grid, kernels)
            start_matrix = np.zeros((7, 7))
            system(theta_start, 0.0, start_matrix)
            flux_object = int(mbs.AddObject(eii.ObjectGenericODE1(
                name=f"{name}_flux_equations", nodeNumbers=[flux_node, unit_node],
                systemMatrix=start_matrix, rhsVector=[0.0] * 7)))
            pre_step = _fast_pre_step(set_parameter, exu.ObjectIndex(flux_object), system, h, pole_pairs, theta_ref,
                                      omega_ref, rc, rotor_state, rotor_angle, rotor_speed, rotor_voltage)

    rotor_marker = int(mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=rotor_node, coordinate=rc)))

    def torque_load_function(mbs_, t, load):
        theta = rotor_angle(t)
        # tolist(): GetNodeOutput gives a numpy array, and arithmetic on numpy scalars is ~4x slower
        # than on floats (kernel.currents: 6.1 vs 1.7 µs).
        psa, psb, psc, pra, prb, prc = node_output(flux_node, flux_output).tolist()
        # Recomputed, not cached from flux_rhs: checking that the cached state is current needs the
        # same two reads (≈ 4 µs) that dominate this function; the torque itself costs 0.5 µs.
        return k_torque(theta, psa, psb, psc, pra, prb, prc)

    load = None
    if torque_load and not in_kernel:  # the kernel form's connector applies T_em itself
        load = int(mbs.AddLoad(eii.LoadCoordinate(name=f"{name}_torque", markerNumber=rotor_marker,
                                                    loadUserFunction=torque_load_function)))

    def torque(t: float, q: float) -> float:
        # q is the caller's current iterate of the rotor coordinate: no read of the rotor node needed
        psa, psb, psc, pra, prb, prc = node_output(flux_node, flux_output).tolist()
        return k_torque(theta_ref + pole_pairs * q + p_omega_ref * t, psa, psb, psc, pra, prb, prc)

    current_sensor = torque_sensor = power_sensor = None
    if sensors:
        def state(mbs_, t):
            return rotor_angle(t), node_output(flux_node, flux_output).tolist()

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
        rates = list(kernel.flux_derivative(theta, *voltage(t), *psi))
        if rotor_voltage is not None:
            rates[3:] = [r + v for r, v in zip(rates[3:], rotor_voltage.tolist())]
        return rates

    # the machine's formulas as data plus the object that writes them into a generated kernel
    torque_description = MachineSource(generator, grid, theta_ref, omega_ref).description()
    return GeneratorItems(flux_node=flux_node, flux_object=flux_object, rotor_marker=rotor_marker,
                          torque_load=load, current_sensor=current_sensor, torque_sensor=torque_sensor,
                          power_sensor=power_sensor, rotor_node=rotor_node, rotor_coordinate=rc,
                          flux_rates=flux_rates, torque=torque, pre_step=pre_step,
                          torque_description=torque_description, rotor_voltage=rotor_voltage, flux_output=flux_output,
                          flux_equations=flux_equations, step_hook=[None] if in_kernel else None,
                          flux_state=flux_state if in_kernel else None)


def add_machine_connector(mbs: exu.MainSystem, items: GeneratorItems, kernels: str = "auto") -> int:
    """With ``flux_equations='kernel'`` and a generator rotor that is no stage member (a Node1D, e.g. behind an
    output shaft): one ObjectGenericODE2 over [the rotor node, the flux node] whose generated kernel applies
    T_em to the rotor and carries eq. (6) with its analytic Jacobian (the machine alone of
    :func:`mbs_models.kernels.flux_form_source`); mass matrix 1 on the six flux coordinates. Returns the
    object. Call before ``mbs.Assemble()``."""
    from mbs_models import kernels as _kernels
    if items.flux_equations != "kernel":
        raise ParameterError("flux_equations", items.flux_equations, "the machine connector carries the 'kernel' form")
    if len(np.atleast_1d(mbs.GetNodeParameter(items.rotor_node, "initialCoordinates"))) != 1:
        raise ParameterError("rotor_node", items.rotor_node, "the machine connector needs a Node1D rotor (a stage "
                             "member carries the fluxes in its own connector: mbs_models.stage.attach_flux_form)")
    backend = _kernels.resolve_backend(kernels) or "python"
    # with a flux state ψ goes by the trapezoidal rule (mbs_models.flux_trapezoid)
    kern = _kernels.compile_flux_form(_kernels.machine_description(items.torque_description), backend, own_rotor=True,
                                      trapezoid=items.flux_state is not None)
    force, jacobian = _kernels.exudyn_flux_form_functions(kern, items.rotor_voltage, items.step_hook,
                                                          exu.MatrixContainer(), state=items.flux_state)
    mass = np.zeros((7, 7))
    mass[1:, 1:] = np.eye(6)
    return int(mbs.AddObject(eii.ObjectGenericODE2(name="generator_machine", nodeNumbers=[items.rotor_node, items.flux_node],
                                                   massMatrix=mass, forceUserFunction=force, jacobianUserFunction=jacobian)))


def flux_system_source(a0: np.ndarray, ac: np.ndarray, a_s: np.ndarray, grid: GridParameters,
                       name: str = "flux_system") -> str:
    """Source of ``flux_system(theta, t, A)``, which fills the 7x7 array A with A'(θ, t) = [[A₀ + cos θ A_c +
    sin θ A_s, b(t)], [0, 0]] of the 'matrix' flux equations with the voltage as the column of a unit coordinate:
    b(t) = [v_s(t), 0, 0, 0] (:func:`electrical.grid.voltage_function`'s grid: unbalance and harmonics included).
    Every entry is written out with its constants, zero terms left out. The caller's array: allocating and
    returning one would cost more than the entries (0.8 µs a call with numba's JIT, 1.8 µs ahead of time)."""
    from electrical.machine_kernel import emit_stator_voltage
    from mbs_models.codegen import Writer, assemble, literal
    w = Writer()
    w("c = cos(theta)")
    w("s = sin(theta)")
    w("A[:, :] = 0.0")
    for i in range(6):
        for j in range(6):
            terms = ([literal(a0[i, j])] if a0[i, j] != 0.0 else []) + \
                ([f"c * {literal(ac[i, j])}"] if ac[i, j] != 0.0 else []) + \
                ([f"s * {literal(a_s[i, j])}"] if a_s[i, j] != 0.0 else [])
            if terms:
                w(f"A[{i}, {j}] = " + " + ".join(terms))
    for k, v in enumerate(emit_stator_voltage(w, grid)):
        w(f"A[{k}, 6] = {v}")
    w("return 0.0")
    return assemble(w.tables, [(name, ["theta", "t", "A"], w.lines)])


def flux_system_function(a0, ac, a_s, grid: GridParameters, kernels: str | None = "auto") -> Callable:
    """``flux_system(theta, t, A)`` of :func:`flux_system_source` (fills the 7x7 float64 array A), loaded by
    :func:`mbs_models.kernels.load_source` (numba when ``kernels`` resolves to it, else plain Python)."""
    from mbs_models.kernel_cache import load_source, resolve_backend
    backend = resolve_backend(kernels or "auto") or "python"
    functions, _ = load_source(flux_system_source(a0, ac, a_s, grid), {"flux_system": (2, (2,))}, backend)
    return functions["flux_system"]


def _fast_pre_step(set_parameter, flux_object, system, h, pole_pairs, theta_ref, omega_ref, rc, rotor_state,
                   rotor_angle, rotor_speed, rotor_voltage=None):
    """The 'matrix' pre-step with the rotor state of the last force call (see ``rotor_state`` of
    :func:`add_generator`) and A'(θ, t) from a generated kernel: θ(t_n) + h θ̇(t_n) at t_{n+1} = t, then one
    SetObjectParameter of the 7x7 system matrix (flux equations and voltage; a fed rotor's voltages in rows 3-5
    of the unit coordinate's column)."""
    record = rotor_state if rotor_state is not None else [None, None, None]
    tolerance = 1e-6 * h
    matrix = np.zeros((7, 7))  # filled at every step (SetObjectParameter copies it)
    p_h, p_omega, p_omega_h = pole_pairs * h, pole_pairs * omega_ref, pole_pairs * omega_ref * h

    def pre_step(mbs_, t: float) -> None:
        last_t = record[0]
        if last_t is not None and abs(last_t - (t - h)) < tolerance:
            theta = theta_ref + pole_pairs * record[1][rc] + p_omega * last_t + p_h * record[2][rc] + p_omega_h
        else:
            theta = rotor_angle(t - h) + p_h * rotor_speed()
        system(theta, t, matrix)
        if rotor_voltage is not None:   # the unit coordinate's column, rows 3-5 (three scalar stores: 0.4 µs)
            matrix[3, 6], matrix[4, 6], matrix[5, 6] = rotor_voltage.tolist()
        set_parameter(flux_object, "systemMatrix", matrix)
    return pre_step


def initialize_flux_rates(mbs: exu.MainSystem, items: GeneratorItems, start_time: float = 0.0) -> None:
    """Set the initial dψ/dt of the flux coordinates to eq. (6) at ``start_time`` [s]; call after
    ``mbs.Assemble()`` and before solving.

    Why: Exudyn's GeneralizedAlpha integrates ODE1 coordinates with the trapezoidal rule and
    starts them with a zero derivative (it computes initial accelerations for ODE2 only). That
    puts h/2·dψ/dt(0) (≈ 0.017 Wb at h = 1e-4 s, 326 V) into the first step: a run started
    from the steady state jumps by 5 % in torque and needs about a second to recover.
    """
    if items.flux_equations == "kernel":
        return  # ODE2 coordinates: the solver computes their initial accelerations, dψ/dt(0), itself
    initial = exu.ConfigurationType.Initial
    angle = np.atleast_1d(mbs.GetNodeOutput(items.rotor_node, _COORDS, configuration=initial))[items.rotor_coordinate]
    reference = np.atleast_1d(mbs.GetNodeParameter(items.rotor_node, "referenceCoordinates"))[items.rotor_coordinate]
    psi = mbs.GetNodeOutput(items.flux_node, _COORDS, configuration=initial)
    rates = items.flux_rates(require_finite("start_time", start_time), float(reference + angle), psi)
    ode1_t = np.array(mbs.systemData.GetODE1Coordinates_t(configuration=initial))
    ode1_t[mbs.systemData.GetNodeLTGODE1(items.flux_node)] = rates
    mbs.systemData.SetODE1Coordinates_t(ode1_t.tolist(), configuration=initial)
