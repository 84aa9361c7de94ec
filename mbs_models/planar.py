"""Planar fidelity of the planetary stage: rotation and in-plane translation of every member (docs/model.md section 3).

Each member is a NodeRigidBody2D (x, y, θ; θ accumulates) with an ObjectRigidBody2D. Central members (sun,
carrier, ring) are held to ground in x and y by a rigid joint (ObjectConnectorCoordinate, exact; a rigid sun and
carrier share one ObjectConnectorCoordinateVector, the same four equations) or a bearing
(ObjectConnectorCoordinateSpringDamper on x and on y: isotropic stiffness and damping); planets sit on the
carrier on a rigid pin (ObjectJointRevolute2D) or a pin bearing (ObjectConnectorCartesianSpringDamper between
the carrier's pin point and the planet centre). The ring is fixed (no body), or a body with its bearing and a
torsional support (spring, or a constraint when only its bearing is elastic).

On generated kernels the elastic bearings are no connectors of their own but terms of the mesh kernel
(``bearings_in_kernel``); their series come from the node coordinates after the run (:func:`bearing_series`).
A drive-train run of a stage whose supports are all rigid is built in minimal coordinates instead, the
rotations alone (:func:`planar_model`, the k → ∞ limit), with its supports' reactions from the mesh forces'
balance (:func:`rigid_support_reactions`).

The meshes are one ObjectGenericODE2 over all nodes, whose user function evaluates
:func:`mbs_models.kinematics.planar_mesh_deflections` (Lin and Parker 1999 with the torsional form's sign)
and returns Q = −F ∂δ/∂q. Because the planets are bodies of their own, the carrier's inertia here is J_c
(the N M_p a² of the torsional form comes from the planets' masses through the pins, as do the centripetal
and Coriolis terms).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import mesh as _mesh
from .kinematics import StageMeshLaw, planar_mesh_deflections
from .parameters import GearboxParameters, stage_geometry, stage_inertia
from .stage_functions import initial_state, planet_mesh_functions
from .stage_items import PlanetaryStageItems


def add_node_sensors(mbs, nodes) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """A SensorNode of each node's coordinates and one of their rates, stored every step (C++): (angle sensors,
    speed sensors) as :class:`mbs_models.stage_items.PlanetaryStageItems` reads them."""
    import exudyn as exu
    from exudyn.itemInterface import SensorNode
    return tuple(tuple(mbs.AddSensor(SensorNode(nodeNumber=nd, outputVariableType=kind, storeInternal=True,
                                                writeToFile=False)) for nd in nodes)
                 for kind in (exu.OutputVariableType.Coordinates, exu.OutputVariableType.Coordinates_t))


def _planar_state_function(law: StageMeshLaw, centre_distance: float, alpha_sp: float, alpha_rp: float):
    """state(i, sun3, θ_c, planet3, ring3, sun3_t, ω_c, planet3_t, ring3_t, k_sp, k_rp, x_sp, x_rp, ẋ) →
    (δ_sp, F_sp, g_sp, δ_rp, F_rp, g_rp): the planar mesh law of planet i (floats). The deflections are
    planar (:func:`mbs_models.kinematics.planar_mesh_deflections`); the transmission error, the modifiers and
    the force law are the torsional model's own (:func:`mbs_models.stage_functions.planet_mesh_functions`)."""
    finish = planet_mesh_functions(law).finish
    rbs, rbp, rbr = law.rb_sun, law.rb_planet, law.rb_ring
    psi = law.planet_angles
    amps, phases, form = law.te_amplitudes, law.te_phases, law.te_form
    with_te = any(x != 0.0 for x in amps)
    te, cos, sin = _mesh.transmission_errors, math.cos, math.sin
    a = centre_distance

    def state(i, sun, thc, planet, ring, sun_t, wc, planet_t, ring_t, ksp, krp, x_sp, x_rp, x_rate):
        d_sp, g_sp, d_rp, g_rp = planar_mesh_deflections(rbs, rbp, rbr, a, psi[i], alpha_sp, alpha_rp, sun, thc,
                                                         planet, ring)
        v_sp = (g_sp[0] * sun_t[0] + g_sp[1] * sun_t[1] + g_sp[2] * sun_t[2] + g_sp[3] * wc
                + g_sp[4] * planet_t[0] + g_sp[5] * planet_t[1] + g_sp[6] * planet_t[2])
        v_rp = (g_rp[0] * wc + g_rp[1] * planet_t[0] + g_rp[2] * planet_t[1] + g_rp[3] * planet_t[2]
                + g_rp[4] * ring_t[0] + g_rp[5] * ring_t[1] + g_rp[6] * ring_t[2])
        te17 = te(form, amps, phases, sun[2], thc, planet[2], psi[i], ring[2], sun_t[2], wc, planet_t[2], ring_t[2],
                  cos, sin) if with_te else None
        d_sp, f_sp, d_rp, f_rp = finish(i, d_sp, v_sp, d_rp, v_rp, te17, ksp, krp, x_sp, x_rp, x_rate)
        return d_sp, f_sp, g_sp, d_rp, f_rp, g_rp

    return state


def add_planar_stage(mbs, gearbox: GearboxParameters, law: StageMeshLaw, sun_extra_inertia: float = 0.0,
                     carrier_extra_inertia: float = 0.0, initial_carrier_speed: float = 0.0,
                     preload_carrier_torque: float = 0.0, mesh_sensors: str = "per_mesh", node_sensors: bool = True,
                     prefix: str = "stage", ground: tuple[int, int] | None = None, bearings_in_kernel: bool = False):
    """Planar stage (see the module's text); called by :func:`mbs_models.stage.add_planetary_stage`.

    bearings_in_kernel : the elastic bearings are no connectors of their own but part of the mesh kernel
        (``items.extra['kernel_bearings']``, {member: (k, c)}; :func:`mbs_models.kernel_bearings.emit_planar_bearings`):
        the caller then gives the connector its generated kernels. Measured on examples/planar_bearings.toml
        (ten spring-damper connectors), docs/model.md section 3."""
    from exudyn.itemInterface import (MarkerBodyPosition, MarkerNodeCoordinate, MarkerNodeCoordinates, MarkerNodeRigid,
                                      NodePointGround, NodeRigidBody2D, ObjectConnectorCartesianSpringDamper,
                                      ObjectConnectorCoordinate, ObjectConnectorCoordinateSpringDamper,
                                      ObjectConnectorCoordinateVector, ObjectGenericODE2, ObjectJointRevolute2D,
                                      ObjectRigidBody2D, SensorUserFunction)

    n = law.number_of_planets
    geo = stage_geometry(gearbox)
    inertia = stage_inertia(gearbox, sun_extra_inertia)
    supports = gearbox.supports
    a = gearbox.centre_distance
    ring_body = not supports.ring_fixed
    angles, speeds = initial_state(gearbox, law, initial_carrier_speed, preload_carrier_torque)
    wc = initial_carrier_speed

    if ground is None:
        node_ground = mbs.AddNode(NodePointGround())
        marker_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node_ground, coordinate=0))
    else:
        node_ground, marker_ground = ground
    support_items: list[int] = []
    bearings: dict[str, tuple[int, ...]] = {}  # elastic bearings: member → its spring-damper connector(s)
    kernel_bearings: dict[str, tuple[float, float]] = {}  # or, in the mesh kernel: member → (k, c)

    def body(name, mass, j, ref_xy, v_xy, angle, speed):
        node = mbs.AddNode(NodeRigidBody2D(name=f"{prefix}_{name}", referenceCoordinates=[ref_xy[0], ref_xy[1], 0.0],
                                           initialCoordinates=[0.0, 0.0, angle],
                                           initialVelocities=[v_xy[0], v_xy[1], speed]))
        obj = mbs.AddObject(ObjectRigidBody2D(name=f"{prefix}_{name}_body", mass=mass, inertia=j, nodeNumber=node))
        markers = [mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=c)) for c in range(3)]
        return node, obj, markers

    def hold(markers, bearing, member):
        if bearings_in_kernel and not bearing.rigid:
            kernel_bearings[member] = (bearing.stiffness, bearing.damping)
            return
        for m in markers[:2]:
            if bearing.rigid:
                support_items.append(mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[marker_ground, m])))
            else:
                support_items.append(mbs.AddObject(ObjectConnectorCoordinateSpringDamper(
                    markerNumbers=[marker_ground, m], stiffness=bearing.stiffness, damping=bearing.damping)))
        if not bearing.rigid:
            bearings[member] = (support_items[-2], support_items[-1])  # x, y

    j_car = inertia.inertia_carrier + carrier_extra_inertia
    ns, bs, ms = body("sun", gearbox.sun.translational_mass, inertia.inertia_sun, (0, 0), (0, 0), angles[0], speeds[0])
    nc, bc, mc = body("carrier", gearbox.carrier.mass if gearbox.carrier.mass is not None
                      else 2.0 * gearbox.carrier.equivalent_mass, j_car, (0, 0), (0, 0), angles[1], speeds[1])
    if supports.sun.rigid and supports.carrier.rigid:
        # x_s = y_s = x_c = y_c = 0 as one linear constraint object over both nodes' coordinates (the same four
        # equations as four ObjectConnectorCoordinate; measured 0.5-1.3 µs a step less on the paper's run)
        support_items.append(mbs.AddObject(ObjectConnectorCoordinateVector(
            markerNumbers=[mbs.AddMarker(MarkerNodeCoordinates(nodeNumber=ns)),
                           mbs.AddMarker(MarkerNodeCoordinates(nodeNumber=nc))],
            scalingMarker0=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
            scalingMarker1=[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            offset=[0.0, 0.0, 0.0, 0.0])))
    else:
        hold(ms, supports.sun, "sun")
        hold(mc, supports.carrier, "carrier")
    planets = []
    for i, psi in enumerate(law.planet_angles):
        ref = (a * math.cos(psi), a * math.sin(psi))
        planets.append(body(f"planet{i}", inertia.mass_planet, inertia.inertia_planet, ref,
                            (-wc * ref[1], wc * ref[0]), angles[2 + i], speeds[2 + i]))
    pin_markers = []
    for i, psi in enumerate(law.planet_angles):
        m_car = mbs.AddMarker(MarkerBodyPosition(bodyNumber=bc, localPosition=[a * math.cos(psi), a * math.sin(psi), 0.0]))
        m_pl = mbs.AddMarker(MarkerBodyPosition(bodyNumber=planets[i][1], localPosition=[0.0, 0.0, 0.0]))
        pin_markers.append((m_car, m_pl))
        pin = supports.planet
        if pin.rigid:
            support_items.append(mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[m_car, m_pl])))
        elif bearings_in_kernel:
            kernel_bearings["planet"] = (pin.stiffness, pin.damping)
        else:
            support_items.append(mbs.AddObject(ObjectConnectorCartesianSpringDamper(
                markerNumbers=[m_car, m_pl], stiffness=[pin.stiffness, pin.stiffness, 0.0],
                damping=[pin.damping, pin.damping, 0.0])))
            bearings[f"planet{i}"] = (support_items[-1],)  # one connector for x and y
    nr = br = None
    mr: list[int] = []
    if ring_body:
        nr, br, mr = body("ring", gearbox.ring.translational_mass, inertia.inertia_ring, (0, 0), (0, 0), 0.0, 0.0)
        hold(mr, supports.ring, "ring")
        if supports.ring_torsional_stiffness is None:
            support_items.append(mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[marker_ground, mr[2]])))
        else:
            support_items.append(mbs.AddObject(ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[marker_ground, mr[2]], stiffness=supports.ring_torsional_stiffness,
                damping=supports.ring_torsional_damping)))

    state = _planar_state_function(law, a, geo.pressure_angle_sp, geo.pressure_angle_rp)
    k_sp = tuple(m.scalar_stiffness() for m in law.meshes_sp)
    k_rp = tuple(m.scalar_stiffness() for m in law.meshes_rp)
    zr = law.teeth_ring / (2.0 * math.pi)
    g_sp, g_rp = law.gamma_sp, law.gamma_rp
    size = 3 * (3 + n) if ring_body else 3 * (2 + n)
    i_ring = 3 * (2 + n)
    zero3 = (0.0, 0.0, 0.0)

    def evaluate(q, v, out):
        sun, sun_t = (q[0], q[1], q[2]), (v[0], v[1], v[2])
        thc, w_c = q[5], v[5]
        if ring_body:
            ring, ring_t = (q[i_ring], q[i_ring + 1], q[i_ring + 2]), (v[i_ring], v[i_ring + 1], v[i_ring + 2])
        else:
            ring = ring_t = zero3
        phi = zr * (thc - ring[2])  # the stage's one mesh phase (docs/model.md section 3)
        phi_rate = zr * (w_c - ring_t[2])
        states = []
        for i in range(n):
            j = 6 + 3 * i
            x_sp, x_rp = phi - g_sp[i], phi - g_rp[i]
            s = state(i, sun, thc, (q[j], q[j + 1], q[j + 2]), ring, sun_t, w_c, (v[j], v[j + 1], v[j + 2]), ring_t,
                      k_sp[i](x_sp), k_rp[i](x_rp), x_sp, x_rp, phi_rate)
            states.append(s)
            if out is not None:
                f_sp, gs, f_rp, gr = s[1], s[2], s[4], s[5]
                out[0] -= f_sp * gs[0]
                out[1] -= f_sp * gs[1]
                out[2] -= f_sp * gs[2]
                out[5] -= f_sp * gs[3] + f_rp * gr[0]
                out[j] -= f_sp * gs[4] + f_rp * gr[1]
                out[j + 1] -= f_sp * gs[5] + f_rp * gr[2]
                out[j + 2] -= f_sp * gs[6] + f_rp * gr[3]
                if ring_body:
                    out[i_ring] -= f_rp * gr[4]
                    out[i_ring + 1] -= f_rp * gr[5]
                    out[i_ring + 2] -= f_rp * gr[6]
        return states

    def force(mbs_, t, item, q, q_t):
        out = [0.0] * size
        evaluate(q, q_t, out)
        return out

    nodes = [ns, nc, *(p[0] for p in planets)] + ([nr] if ring_body else [])
    connector = mbs.AddObject(ObjectGenericODE2(name=f"{prefix}_meshes", nodeNumbers=nodes,
                                                massMatrix=np.zeros((size, size)), forceUserFunction=force))

    sensor_angles, sensor_speeds = add_node_sensors(mbs, nodes) if node_sensors else ((), ())
    ltg: list[int] = []
    cache: dict[str, Any] = {"t": None, "states": None}

    def states_at(mbs_, t):
        if cache["t"] != t:
            if not ltg:
                for nd in nodes:
                    start = mbs_.GetNodeODE2Index(nd)
                    ltg.extend((start, start + 1, start + 2))
            q_all = mbs_.systemData.GetODE2Coordinates()
            v_all = mbs_.systemData.GetODE2Coordinates_t()
            cache["t"], cache["states"] = t, evaluate([float(q_all[j]) for j in ltg], [float(v_all[j]) for j in ltg], None)
        return cache["states"]

    sensors_sp, sensors_rp, sensor_meshes = (), (), None
    if mesh_sensors == "per_mesh":
        def per_mesh(i, offset):
            def sensor(mbs_, t, sensorNumbers, factors, configuration):
                s = states_at(mbs_, t)[i]
                return [s[offset], s[offset + 1]]
            return sensor
        sensors_sp = tuple(mbs.AddSensor(SensorUserFunction(name=f"{prefix}_mesh_sp{i}", sensorUserFunction=per_mesh(i, 0),
                                                            storeInternal=True, writeToFile=False)) for i in range(n))
        sensors_rp = tuple(mbs.AddSensor(SensorUserFunction(name=f"{prefix}_mesh_rp{i}", sensorUserFunction=per_mesh(i, 3),
                                                            storeInternal=True, writeToFile=False)) for i in range(n))
    elif mesh_sensors == "grouped":
        def grouped(mbs_, t, sensorNumbers, factors, configuration):
            s = states_at(mbs_, t)
            return [x[0] for x in s] + [x[3] for x in s] + [x[1] for x in s] + [x[4] for x in s]
        sensor_meshes = mbs.AddSensor(SensorUserFunction(name=f"{prefix}_meshes_sensor", sensorUserFunction=grouped,
                                                         storeInternal=True, writeToFile=False))

    return PlanetaryStageItems(
        fidelity="planar", gearbox=gearbox, law=law, connector="grouped",
        node_sun=ns, node_carrier=nc, node_planets=tuple(p[0] for p in planets), node_ring=nr,
        body_sun=bs, body_carrier=bc, body_planets=tuple(p[1] for p in planets), body_ring=br,
        node_ground=node_ground, marker_ground=marker_ground, marker_sun=ms[2], marker_carrier=mc[2],
        marker_planets=tuple(p[2][2] for p in planets), marker_ring=mr[2] if mr else None,
        mesh_connectors=(connector,), support_connectors=tuple(support_items),
        sensor_angles=sensor_angles, sensor_speeds=sensor_speeds, sensors_sp=sensors_sp, sensors_rp=sensors_rp,
        sensor_meshes=sensor_meshes, inertia_sun=inertia.inertia_sun, inertia_carrier=j_car,
        inertia_planet=inertia.inertia_planet, inertia_ring=inertia.inertia_ring if ring_body else 0.0,
        rigid_marker_sun=mbs.AddMarker(MarkerNodeRigid(nodeNumber=ns)),
        rigid_marker_carrier=mbs.AddMarker(MarkerNodeRigid(nodeNumber=nc)),
        rigid_marker_planets=tuple(mbs.AddMarker(MarkerNodeRigid(nodeNumber=p[0])) for p in planets),
        rigid_marker_ring=mbs.AddMarker(MarkerNodeRigid(nodeNumber=nr)) if ring_body else None,
        extra={"translation_markers": {"sun": ms[:2], "carrier": mc[:2], "ring": mr[:2]},
               "pin_markers": tuple(pin_markers),
               # elastic bearings only: {member: (x connector, y connector)} for sun, carrier, ring
               # (ObjectConnectorCoordinateSpringDamper), {planetI: (connector,)} for a pin bearing
               # (ObjectConnectorCartesianSpringDamper, carrier pin point to planet centre)
               "bearing_connectors": bearings, "kernel_bearings": kernel_bearings})


def bearing_series(gearbox: GearboxParameters, q: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
    """The elastic bearings' forces F = k d + c ḋ [N] and deflections d [m], x and y, of a planar stage from its
    node coordinates q and velocities v: arrays (samples, 3 M), the members [sun, carrier, planet_0 ..
    planet_{N−1}, ring (when it is a body)] each (x [m], y [m], θ [rad]) as the nodes hold them (x, y the
    displacement from the member's reference position; θ from 0). Series ``F_bearing_<member>_x``,
    ``delta_bearing_<member>_x`` (and _y) for every elastic bearing; a rigid one has none.

    For sun, carrier and ring, d is the centre's displacement from its seat on the ground, d = (x, y). For
    planet i on its pin bearing, d is the planet centre's displacement from the carrier's pin point,
    d = (a cos ψ_i + x_p − x_c − a cos(θ_c + ψ_i), a sin ψ_i + y_p − y_c − a sin(θ_c + ψ_i)), and
    ḋ = (ẋ_p − ẋ_c + a ω_c sin(θ_c + ψ_i), ẏ_p − ẏ_c − a ω_c cos(θ_c + ψ_i)). F is the force of the spring
    and damper, positive along d (the planet pulls its pin along d; the bearing pulls the member back). The
    linear law is the one the run applies (the bearing's connector, or the mesh kernel), so these are its
    forces, computed once after the run instead of sensed at every step."""
    q, v = np.atleast_2d(q), np.atleast_2d(v)
    supports, n, a = gearbox.supports, gearbox.number_of_planets, gearbox.centre_distance
    parts: dict[str, tuple] = {}

    def central(member, j, bearing):
        if not bearing.rigid:
            parts[member] = (bearing, q[:, j], q[:, j + 1], v[:, j], v[:, j + 1])
    central("sun", 0, supports.sun)
    central("carrier", 3, supports.carrier)
    if not supports.planet.rigid:
        xc, yc, thc, vxc, vyc, wc = q[:, 3], q[:, 4], q[:, 5], v[:, 3], v[:, 4], v[:, 5]
        for i, psi in enumerate(gearbox.planet_angles):
            j = 6 + 3 * i
            c, s = np.cos(thc + psi), np.sin(thc + psi)
            parts[f"planet{i}"] = (supports.planet, a * math.cos(psi) + q[:, j] - xc - a * c,
                                   a * math.sin(psi) + q[:, j + 1] - yc - a * s,
                                   v[:, j] - vxc + a * wc * s, v[:, j + 1] - vyc - a * wc * c)
    if not supports.ring_fixed:
        central("ring", 3 * (2 + n), supports.ring)
    series = {}
    for member, (bearing, dx, dy, vx, vy) in parts.items():
        series[f"F_bearing_{member}_x"] = bearing.stiffness * dx + bearing.damping * vx
        series[f"F_bearing_{member}_y"] = bearing.stiffness * dy + bearing.damping * vy
        series[f"delta_bearing_{member}_x"], series[f"delta_bearing_{member}_y"] = dx, dy
    return series


def planar_model(models, reduce: bool = True) -> dict:
    """How a planar run of the stages ``models`` (stage protocol objects, :mod:`mbs_models.gearbox`) is built,
    as its metadata says it: ``{"model": "planar" | "torsional", "translation_coordinates": [members],
    "reason": ...}``. 'planar': the full model of this module, every member with x, y, θ (a chain's members
    named ``s<K>.<member>``). 'torsional': every support is rigid, no member translates, and the run is built
    in minimal coordinates, the rotations alone (``reduce=False`` keeps the full model with its constraints).

    Why that is the planar model and not an approximation of it: with rigid central bearings the sun and the
    carrier stay on the axis (x = y = 0), and a planet on a rigid pin of such a carrier moves with the pin
    point, so Lin and Parker's planet translations relative to the carrier vanish (ζ = η = 0). The planar
    deflections (:func:`mbs_models.kinematics.planar_mesh_deflections`) then equal the torsional ones
    exactly, the planets' translational inertia N m_p a² joins the carrier's rotation (the torsional carrier
    inertia J_c + N m_p a²), and the centripetal force m_p a ω_c² of each planet is a radial pin reaction that
    does no work. The constrained model gives the same line table (tests/test_drivetrain_planar.py) at about
    2.5 times the cost (the constraints' equations and reactions, a larger LU: docs/model.md section 3).
    A partly rigid layout (say a floating sun on a rigid carrier) keeps every translation coordinate and its
    rigid supports as constraints."""
    models = list(models)
    rigid = all(model.rigidly_supported() for model in models)
    if rigid and reduce:
        return {"model": "torsional", "translation_coordinates": [],
                "reason": "every bearing and planet pin is rigid: no member translates (the k -> infinity limit "
                          "of the planar model), so the run carries the rotations alone"}
    prefix = (lambda k: f"s{k}.") if len(models) > 1 else (lambda k: "")
    return {"model": "planar",
            "translation_coordinates": [prefix(k) + m for k, model in enumerate(models, start=1)
                                        for m in model.planar_members()],
            "reason": "rigid supports as constraints (the unreduced model, asked for)" if rigid
                      else "an elastic bearing: every member carries x, y and its rotation"}


def rigid_support_reactions(gearbox: GearboxParameters, law: StageMeshLaw, t: np.ndarray, angles: np.ndarray,
                            speeds: np.ndarray, force_sp: np.ndarray, force_rp: np.ndarray) -> dict[str, np.ndarray]:
    """The rigid supports' reactions [N] of a stage whose supports are all rigid, from the mesh forces'
    balance: ``F_reaction_<member>_x``, ``_y`` for the sun, the carrier, every planet's pin and the ring, in
    the elastic bearings' convention (:func:`bearing_series`: the force the member puts on its support, the
    k → ∞ limit of a bearing's F = k d + c ḋ).

    t [s], angles [rad], speeds [rad/s]: (samples, members) in the stage's member order [sun, carrier,
    planets, (ring)]; force_sp, force_rp [N]: (samples, N) the mesh forces. A planet on its rigid pin moves
    with the pin point p = a (cos Ψ, sin Ψ), Ψ = θ_c + ψ_i, so m_p p̈ = −F_sp g_sp − F_rp g_rp − F_pin with the
    in-plane gradients g of the planar deflections (:func:`mbs_models.kinematics.planar_mesh_deflections` at
    zero translation: the mesh forces' lines of action) and p̈ = a α_c (−sin Ψ, cos Ψ) − a ω_c² (cos Ψ, sin Ψ)
    (α_c from the recorded ω_c): F_pin = −m_p p̈ − F_sp g_sp − F_rp g_rp. The centred members do not
    accelerate: the sun's F = Σ F_sp g_sp(x_s, y_s), the ring's Σ F_rp g_rp(x_r, y_r), and the carrier's
    −Σ F_pin (the planets push their pins along F_pin; the carrier's bearing holds the sum)."""
    from .kinematics import planar_mesh_deflections
    n, a = gearbox.number_of_planets, gearbox.centre_distance
    m_p = stage_inertia(gearbox).mass_planet
    zero = np.zeros(angles.shape[0])
    ths, thc, wc = angles[:, 0], angles[:, 1], speeds[:, 1]
    thr = angles[:, 2 + n] if angles.shape[1] > 2 + n else zero
    alpha_c = np.gradient(wc, t)
    out = {name: zero.copy() for name in ("sun_x", "sun_y", "carrier_x", "carrier_y", "ring_x", "ring_y")}
    for i, psi in enumerate(law.planet_angles):
        _, g_sp, _, g_rp = planar_mesh_deflections(law.rb_sun, law.rb_planet, law.rb_ring, a, psi,
                                                   law.pressure_angle_sp, law.pressure_angle_rp, (zero, zero, ths),
                                                   thc, (zero, zero, angles[:, 2 + i]), (zero, zero, thr),
                                                   cos=np.cos, sin=np.sin)
        fs, fr = force_sp[:, i], force_rp[:, i]
        c, s = np.cos(thc + psi), np.sin(thc + psi)
        acc_x = a * (-alpha_c * s - wc ** 2 * c)
        acc_y = a * (alpha_c * c - wc ** 2 * s)
        pin_x = -m_p * acc_x - fs * g_sp[4] - fr * g_rp[1]
        pin_y = -m_p * acc_y - fs * g_sp[5] - fr * g_rp[2]
        out[f"planet{i}_x"], out[f"planet{i}_y"] = pin_x, pin_y
        out["sun_x"] += fs * g_sp[0]
        out["sun_y"] += fs * g_sp[1]
        out["ring_x"] += fr * g_rp[4]
        out["ring_y"] += fr * g_rp[5]
        out["carrier_x"] -= pin_x
        out["carrier_y"] -= pin_y
    order = ["sun", "carrier"] + [f"planet{i}" for i in range(n)] + ["ring"]
    return {f"F_reaction_{member}_{axis}": out[f"{member}_{axis}"] for member in order for axis in "xy"}


def note_planar_build(description: dict, stages) -> dict:
    """``description`` (:func:`planar_model`) completed by what the build of the stages' items ``stages`` did:
    ``elastic_bearings`` {"mesh_kernel": [members], "connectors": [members]} (the bearings a generated planar
    kernel carries, and those that are Exudyn spring-dampers of their own). Every stage's items are marked
    as a planar run's (``items.extra['planar_run']``, also when reduced to the rotations): a rigidly supported
    stage's record adds its supports' reactions (:func:`rigid_support_reactions`)."""
    from .planar_minimal import translating_members
    stages = list(stages)
    prefix = (lambda k: f"s{k}.") if len(stages) > 1 else (lambda k: "")
    in_kernel, connectors, moving = [], [], []
    for k, items in enumerate(stages, start=1):
        extra = getattr(items, "extra", {})
        extra["planar_run"] = True
        if extra.get("layout"):  # minimal coordinates: the carrier and the planets rotate only
            moving += [prefix(k) + m for m in translating_members(extra["layout"])]
        else:
            moving += [m for m in description["translation_coordinates"] if m.startswith(prefix(k))]
        for member in extra.get("kernel_bearings", {}):
            if member == "planet":
                in_kernel += [f"{prefix(k)}planet{i}" for i in range(len(items.node_planets))]
            else:
                in_kernel.append(prefix(k) + member)
        connectors += [prefix(k) + member for member in extra.get("bearing_connectors", {})]
    out = dict(description, elastic_bearings={"mesh_kernel": in_kernel, "connectors": connectors})
    if any(getattr(items, "extra", {}).get("layout") for items in stages):
        out.update(translation_coordinates=moving, reason="rigid carrier bearing and planet pins: the carrier and the "
                   "planets carry their rotations alone (each planet moves with its pin point); the members listed "
                   "translate on their elastic bearings")
    return out


def planar_linear_solver(simulation_settings) -> None:
    """Set Eigen's dense LU (partial pivoting, ``exu.LinearSolverType.EigenDense``) as the linear solver of a run
    with planar stages, instead of Exudyn's default EXUdense, which inverts the matrix.

    Why: a planar stage's system is about three times the torsional one's (the paper's stage on the 'matrix'
    flux equations: 15 body coordinates, 10 joint equations and 7 flux coordinates against 5 + 7), and the
    inverse grows with its cube: measured on the paper's full-load run (Exudyn's solver timers, 0.3 s) the
    factorization took 15-19 µs a step with EXUdense and 6-7 µs with the LU (the torsional system of 12: 1.1
    µs either way; benchmarks/bench_stage.py --planar-split). The LU does not report a singular matrix as
    EXUdense does; the Newton iteration it leaves unconverged still stops the run (SolverError, then the run's
    diagnosis)."""
    import exudyn as exu
    simulation_settings.linearSolver.solverType = exu.LinearSolverType.EigenDense
