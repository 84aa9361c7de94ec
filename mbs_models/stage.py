"""A planetary stage added to a user's Exudyn ``mbs`` (docs/model.md section 3).

Exudyn has no gear-mesh item, so the meshes are ObjectGenericODE2 items with a zero mass matrix and a
Python ``forceUserFunction(mbs, t, itemNumber, q, q_t)`` over the members' nodes. Exudyn adds the returned
vector to the right-hand side (checked: a constant +1 on a unit inertia accelerates it by +1), so it is the
generalized force Q_j = −F ∂δ/∂θ_j of the mesh forces. Why this item:

* ObjectConnectorCoordinateSpringDamper couples two coordinates without the base-radius factors, and a
  mesh couples three (sun, carrier, planet) or two plus the ring;
* ObjectGenericODE2 carries any law over any nodes, so all 2N meshes of a stage can live in one item
  (``connector="grouped"``, one Python call per residual evaluation: the fast default) or one item per mesh
  (``connector="per_mesh"``: the readable reference; both call the same scalar code, see
  :func:`planet_mesh_state`).

Torsional fidelity: each member is a Node1D + ObjectRotationalMass1D (the cheapest items whose coordinate
accumulates past 2π; docs/model.md section 6.2). The carrier's inertia is J_c + N M_p a², because the planets'
translation on the carrier is not modelled by bodies of their own in this form.

Planar fidelity: see :mod:`mbs_models.planar`.

This module holds the builders; the items they return are in :mod:`mbs_models.stage_items`, the user functions
and the start's static state (plain functions, no Exudyn) in :mod:`mbs_models.stage_functions` (their names
are importable from here too).
"""
from __future__ import annotations

import contextlib
import math
from typing import Callable

import numpy as np

from .kinematics import (FIDELITIES, MeshHistory, StageMeshLaw, check_time_step, mesh_deflections,  # noqa: F401
                         mesh_deflections_and_forces,
                         planet_speed_absolute, resolve_mesh_law, static_mesh_force, sun_speed_from_carrier)
from .parameters import GearboxParameters, stage_inertia
from .planar import add_planar_stage
from .planar_minimal import add_planar_minimal_stage, minimal_layout
from .stage_functions import (PlanetMeshFunctions, _add_kernel_sun_torque, _add_planar_kernel_sun_torque,  # noqa: F401
                              _grouped_force_function, _grouped_jacobian_function, _kernel_extra, _kernel_functions,
                              _mesh_sensor_functions, _per_mesh_force_function, _stage_kernels, _use_planar_kernels,
                              all_transmission_errors, initial_state, planar_kernel_description,
                              planar_kernels_available, planet_mesh_functions)
from .stage_items import PlanetaryStageItems
from .validation import ParameterError, require_choice, require_finite, require_non_negative

CONNECTORS = ("grouped", "per_mesh")
MESH_SENSORS = ("per_mesh", "grouped", "none")


def add_sun_torque(mbs, items: PlanetaryStageItems, torque: Callable[[float, float], float],
                   torque_description: dict | None = None, flux_node: int | None = None) -> None:
    """Apply ``torque(t, q_sun)`` [N·m] (t [s], q_sun the sun's coordinate [rad]: the deviation from the
    reference motion when the stage has one) to the sun inside the grouped mesh connector's user function.

    Why: a torque that depends on the sun's angle (the generator's T_em) would otherwise need a LoadCoordinate
    with a user function of its own, one more Python call per Newton iteration; here it rides on the call the
    meshes make anyway. Its ∂/∂q_sun enters the connector's numerical Jacobian, not the analytic one of
    :func:`_grouped_jacobian_function` (T_em reacts to the sun's angle through the fluxes, far more softly
    than the meshes do: leaving it out changes how Newton converges, not what it converges to). Torsional
    fidelity with ``connector='grouped'``, or a planar stage on generated kernels (with ``torque_description``:
    :func:`mbs_models.stage_functions._add_planar_kernel_sun_torque`). Call before ``mbs.Assemble()``; a second
    call replaces the first torque.

    On the kernel path (``add_planetary_stage(kernels=...)``) give ``torque_description`` (the torque's
    constants, {"kind": "abc_machine", "pole_pairs", "kt", "theta_ref", "omega_ref", "clarke"}: see
    :func:`mbs_models.kernels.check_description`) and ``flux_node`` (the Exudyn node of the six fluxes): T_em is
    then part of the generated kernel; ``torque`` is kept for the readable path.
    """
    on_kernels = items.extra.get("kernels") is not None and torque_description is not None
    if items.fidelity == "planar" and on_kernels:  # the planar force kernel regenerated with T_em on the sun
        _add_planar_kernel_sun_torque(mbs, items, torque_description, flux_node)
        return
    if items.fidelity != "torsional" or items.connector != "grouped":
        raise ParameterError("connector", items.connector,
                             "add_sun_torque needs the torsional fidelity with the 'grouped' connector, or a "
                             "planar stage on generated kernels with the torque's description")
    ring_turns = items.node_ring is not None
    ref = items.reference_speeds
    ref4 = (ref[0], ref[1], ref[2], 0.0) if ref else (0.0,) * 4
    if on_kernels:
        _add_kernel_sun_torque(mbs, items, ring_turns, ref4, torque_description, flux_node)
        return
    mbs.SetObjectParameter(items.mesh_connectors[0], "forceUserFunction",
                           _grouped_force_function(items.law, ring_turns, ref4, sun_torque=torque))



def attach_flux_form(mbs, items: PlanetaryStageItems, machine_description: dict, flux_node: int, rotor_voltage,
                     rotor_node: int | None = None, hook: list | None = None, flux_state=None) -> None:
    """Carry the generator's fluxes in the stage's mesh connector (the flux form, docs/model.md section 12): the
    connector's nodes become the stage's, then ``rotor_node`` (the generator rotor when it is not the sun),
    then ``flux_node`` (a NodeGenericODE2 of six coordinates whose velocities are the fluxes ψ [Wb]); its mass
    matrix is 1 on those six, and one generated kernel (:func:`mbs_models.kernels.flux_form_source`) returns
    the mesh forces, T_em on the rotor and dψ/dt, with a full analytic Jacobian returned in a reused
    ``exudyn.MatrixContainer``.

    ``machine_description`` : the machine's description with its source
    (``electrical.machine_kernel.MachineSource.description()``, i.e. ``GeneratorItems.torque_description``);
    ``rotor_voltage`` : the float64 array (3,) of rotor voltages [V] the kernel reads at every call.
    Needs a stage built with ``kernels=...`` (grouped connector, torsional or planar). ``hook`` (e.g.
    ``GeneratorItems.step_hook``; a new one if None, in ``items.extra['step_hook']``) is a one-element list for
    the run's watchdog, called from the Jacobian function about every 300 steps: no pre-step.
    ``flux_state`` (:func:`mbs_models.flux_trapezoid.new_state` of the run's ρ∞; ``GeneratorItems.flux_state``):
    the fluxes are integrated by the trapezoidal rule while the mechanics keep the integrator's damping; None:
    as the solver's ODE2 velocities (damped too). Call before ``mbs.Assemble()``."""
    import exudyn as exu

    from . import kernels as _kernels
    current = items.extra.get("kernels")
    if current is None or items.connector != "grouped":
        raise ParameterError("kernels", None, "the flux form needs a stage built with generated kernels "
                                              "(add_planetary_stage(kernels=...), grouped connector)")
    ring = items.node_ring is not None
    if items.fidelity == "torsional":
        ref = items.reference_speeds
        desc = items.law.description((ref[0], ref[1], ref[2], 0.0) if ref else (0.0,) * 4, ring)
    else:
        desc = planar_kernel_description(items)  # the law, the ring body and the bearings the kernel carries
    desc["sun_torque"] = machine_description
    kern = _kernels.compile_flux_form(desc, current.backend, own_rotor=rotor_node is not None,
                                      trapezoid=flux_state is not None)
    hook = hook if hook is not None else [None]
    force, jacobian = _kernels.exudyn_flux_form_functions(kern, rotor_voltage, hook, exu.MatrixContainer(),
                                                          state=flux_state)
    connector = items.mesh_connectors[0]
    nodes = [int(nd) for nd in mbs.GetObjectParameter(connector, "nodeNumbers")]
    nodes += ([int(rotor_node)] if rotor_node is not None else []) + [int(flux_node)]
    size, first = kern.layout["size"], kern.layout["fluxes"]
    mass = np.zeros((size, size))
    mass[first:, first:] = np.eye(6)
    mbs.SetObjectParameter(connector, "nodeNumbers", nodes)
    mbs.SetObjectParameter(connector, "massMatrix", mass)
    mbs.SetObjectParameter(connector, "forceUserFunction", force)
    mbs.SetObjectParameter(connector, "jacobianUserFunction", jacobian)
    items.extra.update(kernels=kern, flux_form=kern, step_hook=hook, analytic_jacobian=True)



def add_planetary_stage(mbs, gearbox: GearboxParameters, fidelity: str = "torsional",
                        sun_extra_inertia: float = 0.0, carrier_extra_inertia: float = 0.0,
                        initial_carrier_speed: float = 0.0, preload_carrier_torque: float = 0.0,
                        waveform: str | None = None, phasing: str | None = None, contact_law: str | None = None,
                        te_form: str | None = None, transmission_error: bool = True, damping: bool = True,
                        connector: str = "grouped", mesh_sensors: str = "per_mesh",
                        node_sensors: bool = True, name: str = "stage",
                        reference_motion: bool = False, analytic_jacobian: bool = False, stiffness=None,
                        modifiers: dict | None = None, ground: tuple[int, int] | None = None,
                        kernels: str | None = None, input_node: int | None = None,
                        input_member: str = "carrier", minimal_coordinates: bool = False) -> PlanetaryStageItems:
    """Add a planetary stage (ring, sun, carrier, N planets) to ``mbs``; docs/model.md section 3.

    gearbox : the stage's parameters (supports: ring fixed or on a torsional spring; bearings: planar only)
    fidelity : 'torsional' (rotations only, rigid bearings: the paper's model) or 'planar' (rotation and
        in-plane translation, bearings as spring-dampers; :mod:`mbs_models.planar`)
    sun_extra_inertia, carrier_extra_inertia : inertia lumped into sun (generator rotor) / carrier [kg·m²]
    initial_carrier_speed : ω_c at t = 0 [rad/s]; the others follow at zero deflection
    preload_carrier_torque : T_c [N·m] whose static mesh deflections (mean stiffness, equal sharing,
        T_c/(N(rb_s + rb_r)) per mesh) are set as initial angles, to shorten the start transient
    waveform, phasing, contact_law, te_form : override the gearbox.mesh / transmission_error settings
    transmission_error, damping : False switches the TE (17) / mesh damping (18)-(19) off
    connector : 'grouped' (one ObjectGenericODE2 for all meshes; fastest) or 'per_mesh' (one per mesh)
    mesh_sensors : 'per_mesh' (2N SensorUserFunction, each [δ − e, F]), 'grouped' (one, 4N values) or 'none'
        (fastest; compute them afterwards with ``items.mesh_history(mbs)``)
    node_sensors : add SensorNode angle and speed sensors for every member (cheap, C++)
    name : prefix of the items' names (give each stage of a multi-stage model its own)
    reference_motion : torsional only. True: the nodes hold the deviation from the rigid motion at
        ``initial_carrier_speed`` (absolute angle = q + Ω t), so the mesh deflections never subtract large
        absolute angles and Newton's residual has no rounding floor that grows with the run's length (see
        :func:`default_simulation_settings`). False (default): nodes hold absolute angles.
    analytic_jacobian : grouped connector only (planar: with ``kernels``, which always bring it). True: the
        connector gets the analytic
        jacobianUserFunction of :func:`_grouped_jacobian_function` (one Python call per Jacobian instead of
        about ten numerical-differentiation calls); worth it with a Jacobian per step
        (newton.modifiedNewtonJacUpdatePerStep), which then converges in one iteration per step.
        The forces, hence the answer, are the same.
    stiffness : a user's mesh stiffness instead of the named waveform: a callable k(x) [N/m] of the mesh
        phase x [cycles] (or a stiffness object of :mod:`mbs_models.mesh_law`), for every mesh, or
        ``{"sp": ..., "rp": ...}`` (:func:`mbs_models.kinematics.resolve_mesh_law`)
    modifiers : fault modifiers per mesh, ``{(planet, 'sp'|'rp'): [modifier, ...]}``
        (:class:`mbs_models.mesh_law.StiffnessPulse`, ...); a faulty planet gets its own stiffness call
    ground : (node, marker) of a ground the stage shares with the rest of the model (a NodePointGround and
        a MarkerNodeCoordinate on it, e.g. one ground for a whole gearbox); None adds the stage's own.
    input_node, input_member : torsional only: an existing Node1D (e.g. the previous stage's output member) that
        the ``input_member`` ('carrier' or 'sun') sits on: that member's inertia is added to the node
        (ObjectRotationalMass1D) instead of a node of its own, and the stage starts turned to the node's initial
        angle (its members by their kinematic ratios). With ``reference_motion`` the node must already follow
        the same convention (its coordinate the deviation from the member's Ω t).

    kernels : None (default): the readable Python user functions.
        'numba', 'python' or 'auto' (numba when importable): the connector's force and Jacobian are kernels
        generated from the law's description (:mod:`mbs_models.kernels`: the same law as straight-line float
        code, compiled by numba or run as plain Python; tests/test_kernels.py checks they equal the readable
        functions). A law with a user's stiffness function has no description and keeps the readable path;
        ``items.extra['kernels']`` holds the loaded kernels (None on the readable path). The planar
        fidelity's connector takes the planar force kernel with its analytic Jacobian, and the stage's elastic
        bearings go into that kernel instead of spring-damper connectors of their own
        (:func:`mbs_models.planar.add_planar_stage` ``bearings_in_kernel``).

    minimal_coordinates : planar, on kernels, mesh_sensors 'none': a stage whose carrier and pins are rigid and
        whose sun or ring sits on an elastic bearing is built with the carrier and the planets as rotations
        alone (:mod:`mbs_models.planar_minimal`; the same model, ``items.extra['layout']`` says which members
        translate); otherwise, and by default, every planar member carries x, y and θ.

    Returns a :class:`PlanetaryStageItems`. Call ``mbs.Assemble()`` after adding the rest of the model.
    """
    require_choice("fidelity", fidelity, FIDELITIES)
    require_choice("connector", connector, CONNECTORS)
    require_choice("mesh_sensors", mesh_sensors, MESH_SENSORS)
    require_non_negative("sun_extra_inertia", sun_extra_inertia)
    require_non_negative("carrier_extra_inertia", carrier_extra_inertia)
    require_finite("initial_carrier_speed", initial_carrier_speed)
    require_finite("preload_carrier_torque", preload_carrier_torque)
    law = resolve_mesh_law(gearbox, sun_extra_inertia, waveform=waveform, phasing=phasing,
                           contact_law=contact_law, te_form=te_form, transmission_error=transmission_error,
                           damping=damping, stiffness=stiffness, modifiers=modifiers)
    if fidelity == "planar":
        if reference_motion:
            raise ParameterError("reference_motion", True, "is available for fidelity = 'torsional' only")
        if connector != "grouped":
            raise ParameterError("connector", connector, "the planar fidelity has only the 'grouped' connector")
        if analytic_jacobian and kernels is None:
            raise ParameterError("analytic_jacobian", True, "the planar fidelity's analytic Jacobian is a generated "
                                                            "kernel: give kernels='auto', 'numba' or 'python'")
        if input_node is not None:
            raise ParameterError("input_node", input_node, "is available for fidelity = 'torsional' only")
        layout = minimal_layout(gearbox) if minimal_coordinates and mesh_sensors == "none" else None
        if layout is not None and planar_kernels_available(law, kernels):
            from . import kernels as _kernels
            return add_planar_minimal_stage(mbs, gearbox, law, layout, _kernels.resolve_backend(kernels),
                                            sun_extra_inertia=sun_extra_inertia,
                                            carrier_extra_inertia=carrier_extra_inertia,
                                            initial_carrier_speed=initial_carrier_speed,
                                            preload_carrier_torque=preload_carrier_torque, node_sensors=node_sensors,
                                            prefix=name, ground=ground)
        items = add_planar_stage(mbs, gearbox, law, sun_extra_inertia=sun_extra_inertia,
                                 carrier_extra_inertia=carrier_extra_inertia,
                                 initial_carrier_speed=initial_carrier_speed,
                                 preload_carrier_torque=preload_carrier_torque, mesh_sensors=mesh_sensors,
                                 node_sensors=node_sensors, prefix=name, ground=ground,
                                 bearings_in_kernel=planar_kernels_available(law, kernels))
        if kernels is not None:  # the planar kernels bring their analytic Jacobian (planar_jacobian_source)
            _use_planar_kernels(mbs, items, kernels)
        return items
    if analytic_jacobian and connector != "grouped":
        raise ParameterError("analytic_jacobian", True, "needs connector = 'grouped'")
    require_choice("input_member", input_member, ("carrier", "sun"))
    return _add_torsional_stage(mbs, gearbox, law, sun_extra_inertia, carrier_extra_inertia, initial_carrier_speed,
                                preload_carrier_torque, connector, mesh_sensors, node_sensors, name,
                                reference_motion, analytic_jacobian, ground, kernels,
                                (input_member, input_node) if input_node is not None else None)



def _add_torsional_stage(mbs, gearbox, law, sun_extra_inertia, carrier_extra_inertia, initial_carrier_speed,
                         preload_carrier_torque, connector, mesh_sensors, node_sensors, prefix,
                         reference_motion=False, analytic_jacobian=False, ground=None, kernels=None,
                         attach=None) -> PlanetaryStageItems:
    import exudyn as exu
    from exudyn.itemInterface import (MarkerNodeCoordinate, Node1D, NodePointGround, ObjectConnectorCoordinateSpringDamper,
                                      ObjectGenericODE2, ObjectRotationalMass1D, SensorNode, SensorUserFunction)
    n = law.number_of_planets
    inertia = stage_inertia(gearbox, sun_extra_inertia)
    supports = gearbox.supports
    ring_turns = supports.ring_torsional_stiffness is not None
    j_sun = inertia.inertia_sun
    j_car = inertia.inertia_carrier + n * inertia.mass_planet * gearbox.centre_distance ** 2 + carrier_extra_inertia
    j_p = inertia.inertia_planet
    angles, speeds = initial_state(gearbox, law, initial_carrier_speed, preload_carrier_torque)
    if attach is not None:  # start turned to the existing node's angle, every member by its kinematic ratio
        column = {"sun": 0, "carrier": 1}[attach[0]]
        per_carrier = [sun_speed_from_carrier(gearbox, 1.0), 1.0] + [planet_speed_absolute(gearbox, 1.0)] * n
        delta = float(mbs.GetNodeParameter(attach[1], "initialCoordinates")[0]) - angles[column]
        angles = [a + f / per_carrier[column] * delta for a, f in zip(angles, per_carrier)]
    if ring_turns:
        angles.append(0.0)
        speeds.append(0.0)
    ref4 = (0.0,) * 4
    reference_speeds: tuple[float, ...] = ()
    if reference_motion:
        ref4 = (speeds[0], speeds[1], speeds[2], 0.0)
        reference_speeds = tuple(speeds)
        speeds = [0.0] * len(speeds)

    def member(j: float, angle: float, speed: float, name: str) -> tuple[int, int, int]:
        if attach is not None and attach[0] == name:
            node = attach[1]  # the member sits on the caller's node: its inertia is added there
            body = mbs.AddObject(ObjectRotationalMass1D(name=f"{prefix}_{name}_body", inertia=j, nodeNumber=node))
            return node, body, mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
        name = f"{prefix}_{name}"
        node = mbs.AddNode(Node1D(name=name, referenceCoordinates=[0.0], initialCoordinates=[angle],
                                  initialVelocities=[speed]))
        body = mbs.AddObject(ObjectRotationalMass1D(name=name + "_body", inertia=j, nodeNumber=node))
        marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
        return node, body, marker

    if ground is None:
        node_ground = mbs.AddNode(NodePointGround())
        marker_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node_ground, coordinate=0))
    else:
        node_ground, marker_ground = ground
    ns, bs, ms = member(j_sun, angles[0], speeds[0], "sun")
    nc, bc, mc = member(j_car, angles[1], speeds[1], "carrier")
    planets = [member(j_p, angles[2 + i], speeds[2 + i], f"planet{i}") for i in range(n)]
    node_p = tuple(p[0] for p in planets)
    supports_added = []
    nr = br = mr = None
    if ring_turns:
        nr, br, mr = member(inertia.inertia_ring, 0.0, 0.0, "ring")
        supports_added.append(mbs.AddObject(ObjectConnectorCoordinateSpringDamper(
            markerNumbers=[marker_ground, mr], stiffness=supports.ring_torsional_stiffness,
            damping=supports.ring_torsional_damping)))

    if connector == "grouped":
        nodes = [ns, nc, *node_p] + ([nr] if ring_turns else [])
        size = len(nodes)
        compiled = _stage_kernels(law, ring_turns, ref4, kernels) if kernels is not None else None
        if compiled is not None:
            force_function, jacobian = _kernel_functions(compiled[0], analytic_jacobian, compiled[1])
        else:
            force_function = _grouped_force_function(law, ring_turns, ref4)
            jacobian = {"jacobianUserFunction": _grouped_jacobian_function(law, ring_turns, ref4)} if analytic_jacobian else {}
        connectors = (mbs.AddObject(ObjectGenericODE2(
            name=f"{prefix}_meshes", nodeNumbers=nodes, massMatrix=np.zeros((size, size)),
            forceUserFunction=force_function, **jacobian)),)
    else:
        items = []
        for i in range(n):
            nodes = [ns, nc, node_p[i]] + ([nr] if ring_turns else [])
            items.append(mbs.AddObject(ObjectGenericODE2(
                name=f"{prefix}_mesh_sp{i}", nodeNumbers=nodes, massMatrix=np.zeros((len(nodes), len(nodes))),
                forceUserFunction=_per_mesh_force_function(law, i, "sp", ring_turns, ref4))))
        for i in range(n):
            nodes = [nc, node_p[i]] + ([nr] if ring_turns else [])
            items.append(mbs.AddObject(ObjectGenericODE2(
                name=f"{prefix}_mesh_rp{i}", nodeNumbers=nodes, massMatrix=np.zeros((len(nodes), len(nodes))),
                forceUserFunction=_per_mesh_force_function(law, i, "rp", ring_turns, ref4))))
        connectors = tuple(items)

    coordinate_nodes = [ns, nc, *node_p] + ([nr] if ring_turns else [])
    sensor_angles, sensor_speeds = (), ()
    if node_sensors:
        sensor_angles = tuple(mbs.AddSensor(SensorNode(nodeNumber=nd, outputVariableType=exu.OutputVariableType.Coordinates,
                                                       storeInternal=True, writeToFile=False))
                              for nd in coordinate_nodes)
        sensor_speeds = tuple(mbs.AddSensor(SensorNode(nodeNumber=nd, outputVariableType=exu.OutputVariableType.Coordinates_t,
                                                       storeInternal=True, writeToFile=False))
                              for nd in coordinate_nodes)
    ltg_cache: list[int] = []

    def ltg() -> list[int]:
        if not ltg_cache:  # global ODE2 indices exist only after Assemble
            ltg_cache.extend(mbs.GetNodeODE2Index(nd) for nd in coordinate_nodes)
        return ltg_cache

    sensors_sp, sensors_rp, sensor_meshes = (), (), None
    if mesh_sensors != "none":
        per_mesh, grouped = _mesh_sensor_functions(law, ltg, ring_turns, ref4)
        if mesh_sensors == "per_mesh":
            sensors_sp = tuple(mbs.AddSensor(SensorUserFunction(name=f"{prefix}_mesh_sp{i}", sensorUserFunction=per_mesh(i, "sp"),
                                                                storeInternal=True, writeToFile=False)) for i in range(n))
            sensors_rp = tuple(mbs.AddSensor(SensorUserFunction(name=f"{prefix}_mesh_rp{i}", sensorUserFunction=per_mesh(i, "rp"),
                                                                storeInternal=True, writeToFile=False)) for i in range(n))
        else:
            sensor_meshes = mbs.AddSensor(SensorUserFunction(name=f"{prefix}_meshes_sensor", sensorUserFunction=grouped,
                                                             storeInternal=True, writeToFile=False))

    return PlanetaryStageItems(
        fidelity="torsional", gearbox=gearbox, law=law, connector=connector,
        node_sun=ns, node_carrier=nc, node_planets=node_p, node_ring=nr,
        body_sun=bs, body_carrier=bc, body_planets=tuple(p[1] for p in planets), body_ring=br,
        node_ground=node_ground, marker_ground=marker_ground, marker_sun=ms, marker_carrier=mc,
        marker_planets=tuple(p[2] for p in planets), marker_ring=mr, mesh_connectors=connectors,
        support_connectors=tuple(supports_added), sensor_angles=sensor_angles, sensor_speeds=sensor_speeds,
        sensors_sp=sensors_sp, sensors_rp=sensors_rp, sensor_meshes=sensor_meshes,
        inertia_sun=j_sun, inertia_carrier=j_car, inertia_planet=j_p,
        inertia_ring=inertia.inertia_ring if ring_turns else 0.0, reference_speeds=reference_speeds,
        extra=_kernel_extra(compiled, analytic_jacobian) if connector == "grouped" else {})


def default_simulation_settings(step: float, end_time: float, absolute_tolerance: float = 1e-4,
                                spectral_radius: float = 0.6):
    """Exudyn settings for a stage run: GeneralizedAlpha, fixed step [s], no files, no output.

    absolute_tolerance : Newton's absolute residual tolerance. The default 1e-10 sits below the rounding
        floor of mesh forces computed from absolute angles of ~1e3 rad (docs/model.md section 6.2), which makes the
        solver cut steps silently (docs/model.md section 6.2 has the measurement behind 1e-4).
    """
    import exudyn as exu
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.timeIntegration.numberOfSteps = max(1, int(round(end_time / step)))
    ss.timeIntegration.endTime = end_time
    ss.timeIntegration.verboseMode = 0
    ss.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    ss.timeIntegration.newton.absoluteTolerance = absolute_tolerance
    ss.solution.sensors.writePeriod = step  # sensors store every step (uniform samples at a fixed step)
    return ss


@contextlib.contextmanager
def python_user_functions_expected():
    """Within this context Exudyn's solver does not warn about memory allocations in every step.

    Why: the warning fires for any Python user function (each call makes a few Python objects), which a
    gearsig stage always has; it is expected and harmless. Exudyn 1.13 does not read its
    ``solverCheckMemoryAllocations`` flag, so the check's threshold
    (``exudyn.solver.solverCheckMemoryAllocationsThreshold``) is raised for the solve and restored after."""
    import exudyn.solver as exu_solver
    threshold = exu_solver.solverCheckMemoryAllocationsThreshold
    exu_solver.solverCheckMemoryAllocationsThreshold = math.inf
    try:
        yield
    finally:
        exu_solver.solverCheckMemoryAllocationsThreshold = threshold

