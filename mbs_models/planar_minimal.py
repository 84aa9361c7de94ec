"""The planar stage in minimal coordinates where its supports allow it (docs/model.md section 3.9): with a rigid
carrier bearing and rigid planet pins the carrier and the planets carry their rotations alone (Node1D), since
each planet moves with its pin point; the sun and the ring translate on their elastic bearings
(NodeRigidBody2D). The meshes and those bearings are one generated kernel
(:mod:`mbs_models.kernel_planar_minimal`), so this build needs kernels. The carrier's inertia is
J_c + N m_p a² (the planets' translation on their pins), as in the torsional form.
"""
from __future__ import annotations

import math

import numpy as np

from .kinematics import StageMeshLaw
from .parameters import GearboxParameters, stage_inertia
from .planar import add_node_sensors
from .stage_functions import initial_state
from .stage_items import PlanetaryStageItems


def minimal_layout(gearbox: GearboxParameters) -> dict | None:
    """{"sun": translates, "ring": translates (None: no ring body)} when the carrier and the pins are rigid and
    the sun or the ring sits on an elastic bearing; None otherwise (every support rigid: the torsional model,
    :func:`mbs_models.planar.planar_model`; an elastic carrier or pin: the full planar model)."""
    s = gearbox.supports
    if not (s.carrier.rigid and s.planet.rigid):
        return None
    ring = None if s.ring_fixed else not s.ring.rigid
    if s.sun.rigid and not ring:
        return None
    return {"sun": not s.sun.rigid, "ring": ring}


def translating_members(layout: dict) -> list[str]:
    """The members of a minimal layout that carry x, y."""
    return [m for m in ("sun", "ring") if layout.get(m)]


def expand_states(gearbox: GearboxParameters, layout: dict, q: np.ndarray, v: np.ndarray):
    """The minimal layout's recorded node coordinates q, v (samples, its coordinates) as the full planar
    model's (samples, 3 M) [sun, carrier, planets, (ring)] × (x, y, θ): the carrier centred, each planet at its
    pin point, x = a cos(θ_c + ψ) − a cos ψ, ẋ = −a ω_c sin(θ_c + ψ) (and y), so that the planar model's
    post-processing (mesh deflections, bearing series) reads them unchanged."""
    n, a = gearbox.number_of_planets, gearbox.centre_distance
    samples = q.shape[0]
    zero = np.zeros(samples)
    columns_q, columns_v = [], []
    j = 0

    def take(translates: bool):
        nonlocal j
        if translates:
            out = (q[:, j:j + 3], v[:, j:j + 3])
            j += 3
            return out
        out = (np.column_stack([zero, zero, q[:, j]]), np.column_stack([zero, zero, v[:, j]]))
        j += 1
        return out
    sun = take(layout["sun"])
    car = take(False)
    thc, wc = car[0][:, 2], car[1][:, 2]
    planets = []
    for psi in gearbox.planet_angles:
        pq, pv = take(False)
        c, s = np.cos(thc + psi), np.sin(thc + psi)
        pq[:, 0], pq[:, 1] = a * c - a * math.cos(psi), a * s - a * math.sin(psi)
        pv[:, 0], pv[:, 1] = -a * wc * s, a * wc * c
        planets.append((pq, pv))
    members = [sun, car, *planets] + ([take(layout["ring"])] if layout.get("ring") is not None else [])
    for mq, mv in members:
        columns_q.append(mq)
        columns_v.append(mv)
    assert len(planets) == n and j == q.shape[1]
    return np.column_stack(columns_q), np.column_stack(columns_v)


def add_planar_minimal_stage(mbs, gearbox: GearboxParameters, law: StageMeshLaw, layout: dict, backend: str,
                             sun_extra_inertia: float = 0.0, carrier_extra_inertia: float = 0.0,
                             initial_carrier_speed: float = 0.0, preload_carrier_torque: float = 0.0,
                             node_sensors: bool = True, prefix: str = "stage",
                             ground: tuple[int, int] | None = None) -> PlanetaryStageItems:
    """The planar stage of ``gearbox`` in minimal coordinates (``layout``: :func:`minimal_layout`) on kernels of
    ``backend``; called by :func:`mbs_models.stage.add_planetary_stage` with ``minimal_coordinates``."""
    import exudyn as exu
    from exudyn.itemInterface import (MarkerNodeCoordinate, MarkerNodeRigid, Node1D, NodePointGround, NodeRigidBody2D,
                                      ObjectConnectorCoordinate, ObjectConnectorCoordinateSpringDamper,
                                      ObjectGenericODE2, ObjectRigidBody2D, ObjectRotationalMass1D)

    from . import kernels as _kernels
    n, a = law.number_of_planets, gearbox.centre_distance
    inertia = stage_inertia(gearbox, sun_extra_inertia)
    supports = gearbox.supports
    angles, speeds = initial_state(gearbox, law, initial_carrier_speed, preload_carrier_torque)
    if ground is None:
        node_ground = mbs.AddNode(NodePointGround())
        marker_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node_ground, coordinate=0))
    else:
        node_ground, marker_ground = ground

    def member(name, translates, mass, j, angle, speed):
        if translates:
            node = mbs.AddNode(NodeRigidBody2D(name=f"{prefix}_{name}", referenceCoordinates=[0.0, 0.0, 0.0],
                                               initialCoordinates=[0.0, 0.0, angle], initialVelocities=[0.0, 0.0, speed]))
            body = mbs.AddObject(ObjectRigidBody2D(name=f"{prefix}_{name}_body", mass=mass, inertia=j, nodeNumber=node))
        else:
            node = mbs.AddNode(Node1D(name=f"{prefix}_{name}", referenceCoordinates=[0.0], initialCoordinates=[angle],
                                      initialVelocities=[speed]))
            body = mbs.AddObject(ObjectRotationalMass1D(name=f"{prefix}_{name}_body", inertia=j, nodeNumber=node))
        marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=2 if translates else 0))
        return node, body, marker

    j_car = inertia.inertia_carrier + n * inertia.mass_planet * a ** 2 + carrier_extra_inertia
    ns, bs, ms = member("sun", layout["sun"], gearbox.sun.translational_mass, inertia.inertia_sun, angles[0],
                        speeds[0])
    nc, bc, mc = member("carrier", False, 0.0, j_car, angles[1], speeds[1])
    planets = [member(f"planet{i}", False, 0.0, inertia.inertia_planet, angles[2 + i], speeds[2 + i])
               for i in range(n)]
    nr = br = mr = None
    support_items = []
    if layout.get("ring") is not None:
        nr, br, mr = member("ring", layout["ring"], gearbox.ring.translational_mass, inertia.inertia_ring, 0.0, 0.0)
        if supports.ring_torsional_stiffness is None:
            support_items.append(mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[marker_ground, mr])))
        else:
            support_items.append(mbs.AddObject(ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[marker_ground, mr], stiffness=supports.ring_torsional_stiffness,
                damping=supports.ring_torsional_damping)))
    kernel_bearings = {m: (getattr(supports, m).stiffness, getattr(supports, m).damping)
                       for m in translating_members(layout)}
    nodes = [ns, nc, *(p[0] for p in planets)] + ([nr] if nr is not None else [])
    desc = law.description(fidelity="planar")
    desc.update(ring_body=nr is not None, layout=dict(layout),
                bearings={m: [float(k), float(c)] for m, (k, c) in kernel_bearings.items()})
    kern = _kernels.compile_kernels(desc, backend)
    pair = _kernels.PairKernels(backend=kern.backend, source=kern.source, force=kern.force, jacobian=kern.jacobian,
                                size=kern.size, arguments=kern.force_arguments)
    _, jacobian = _kernels.exudyn_pair_functions(pair, exu.MatrixContainer())
    size = kern.size
    connector = mbs.AddObject(ObjectGenericODE2(name=f"{prefix}_meshes", nodeNumbers=nodes,
                                                massMatrix=np.zeros((size, size)),
                                                forceUserFunction=_kernels.exudyn_force_function(kern),
                                                jacobianUserFunction=jacobian))
    sensor_angles, sensor_speeds = add_node_sensors(mbs, nodes) if node_sensors else ((), ())
    rigid = (lambda node, translates: mbs.AddMarker(MarkerNodeRigid(nodeNumber=node)) if translates else None)
    return PlanetaryStageItems(
        fidelity="planar", gearbox=gearbox, law=law, connector="grouped",
        node_sun=ns, node_carrier=nc, node_planets=tuple(p[0] for p in planets), node_ring=nr,
        body_sun=bs, body_carrier=bc, body_planets=tuple(p[1] for p in planets), body_ring=br,
        node_ground=node_ground, marker_ground=marker_ground, marker_sun=ms, marker_carrier=mc,
        marker_planets=tuple(p[2] for p in planets), marker_ring=mr,
        mesh_connectors=(connector,), support_connectors=tuple(support_items),
        sensor_angles=sensor_angles, sensor_speeds=sensor_speeds, inertia_sun=inertia.inertia_sun,
        inertia_carrier=j_car, inertia_planet=inertia.inertia_planet,
        inertia_ring=inertia.inertia_ring if nr is not None else 0.0,
        rigid_marker_sun=rigid(ns, layout["sun"]), rigid_marker_ring=rigid(nr, layout.get("ring")) if nr else None,
        extra={"kernels": kern, "analytic_jacobian": True, "last_call": [None, None, None], "layout": dict(layout),
               "kernel_bearings": kernel_bearings, "bearing_connectors": {}})
