"""What :func:`mbs_models.stage.add_planetary_stage` adds to a user's ``mbs``: the stage's items and how to read
its recorded state (docs/model.md section 3)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .kernel_cache import compiles_series
from .kinematics import MeshHistory, StageMeshLaw, mesh_deflections_and_forces
from .parameters import GearboxParameters
from .validation import ParameterError


@dataclass
class PlanetaryStageItems:
    """Everything :func:`add_planetary_stage` added to ``mbs`` (Exudyn indices).

    Coordinate order of the stage (``coordinate_nodes``, and the columns of :meth:`coordinates`):
    [sun, carrier, planet_0 .. planet_{N−1}, ring (only if the ring turns)], each the absolute rotation angle
    [rad], positive in the carrier's drive direction, accumulating without wrapping.
    With ``reference_motion=True`` a node's coordinate is the deviation q from the rigid motion: the absolute
    angle is q + Ω t and the speed q̇ + Ω, Ω = ``reference_speeds`` (use :meth:`absolute`).

    Where to attach things (torsional fidelity):
    * drive torque on the carrier: ``mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_carrier, load=T))``
    * generator on the sun: read ``node_sun`` (angle, speed) and apply T_em with a LoadCoordinate on
      ``marker_sun`` (or inside the generator's own user function acting on that node)
    * shaft: :func:`mbs_models.shaft.add_shaft` between ``marker_sun`` and the generator's node
    * a torsional support or brake: ObjectConnectorCoordinateSpringDamper between a member's marker and
      ``marker_ground``
    In the planar fidelity the ``node_*`` are NodeRigidBody2D (x, y, θ), ``marker_*`` are the θ coordinate
    markers and ``rigid_marker_*`` MarkerNodeRigid markers for joints and bearings.
    """

    fidelity: str
    gearbox: GearboxParameters
    law: StageMeshLaw
    connector: str
    node_sun: int
    node_carrier: int
    node_planets: tuple[int, ...]
    node_ring: int | None
    body_sun: int
    body_carrier: int
    body_planets: tuple[int, ...]
    body_ring: int | None
    node_ground: int
    marker_ground: int
    marker_sun: int
    marker_carrier: int
    marker_planets: tuple[int, ...]
    marker_ring: int | None
    mesh_connectors: tuple[int, ...]
    support_connectors: tuple[int, ...] = ()
    sensor_angles: tuple[int, ...] = ()  # one SensorNode (Coordinates) per coordinate node
    sensor_speeds: tuple[int, ...] = ()  # one SensorNode (Coordinates_t) per coordinate node
    sensors_sp: tuple[int, ...] = ()  # per_mesh: per planet, stores [δ_sp − e_sp, F_sp]
    sensors_rp: tuple[int, ...] = ()  # per_mesh: per planet, stores [δ_rp − e_rp, F_rp]
    sensor_meshes: int | None = None  # grouped: stores [δ_sp (N), δ_rp (N), F_sp (N), F_rp (N)]
    inertia_sun: float = 0.0  # kg m², as modelled (extra inertia included)
    inertia_carrier: float = 0.0  # kg m², as modelled (torsional: J_c + N M_p a² + extra)
    inertia_planet: float = 0.0
    inertia_ring: float = 0.0
    reference_speeds: tuple[float, ...] = ()  # Ω per coordinate [rad/s] when reference_motion=True, else ()
    rigid_marker_sun: int | None = None
    rigid_marker_carrier: int | None = None
    rigid_marker_planets: tuple[int, ...] = ()
    rigid_marker_ring: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def coordinate_nodes(self) -> tuple[int, ...]:
        ring = () if self.node_ring is None else (self.node_ring,)
        return (self.node_sun, self.node_carrier, *self.node_planets, *ring)

    def coordinates(self, mbs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(time [s], angles [rad], speeds [rad/s]) recorded by the node sensors, columns in coordinate order;
        made once per read of the sensors (the post-processing asks three times)."""
        recorded = self._recorded(mbs)
        cached = self.extra.get("_coordinates")
        if cached is not None and cached[0] is recorded:
            return cached[1]
        out = self._coordinates_of(*recorded)
        self.extra["_coordinates"] = (recorded, out)
        return out

    def _coordinates_of(self, angles, speeds) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        col = -1  # planar nodes store (x, y, θ): the rotation is the last column
        t = angles[0][:, 0]
        # column by column into column-major arrays (a column of the result is contiguous): as recorded (the
        # compiled mesh histories read these), then with the reference motion, the same sums as q + Ω t
        n, m = t.shape[0], len(angles)
        q, w = np.empty((n, m), order="F"), np.empty((n, m), order="F")
        for k, (a, v) in enumerate(zip(angles, speeds)):
            q[:, k], w[:, k] = a[:, col], v[:, col]
        self.extra["_deviations"] = (q, w)
        if self.reference_speeds:
            ref = [float(x) for x in self.reference_speeds]
            qa, wa = np.empty((n, m), order="F"), np.empty((n, m), order="F")
            for k in range(m):
                np.multiply(t, ref[k], out=qa[:, k])
                qa[:, k] += q[:, k]
                np.add(w[:, k], ref[k], out=wa[:, k])
            q, w = qa, wa
        return t, q, w

    def node_states(self, mbs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(time [s], q, q̇) of every coordinate of the members' nodes as the node sensors recorded them,
        columns in node order: a planar member's (x [m], y [m], θ [rad]), a torsional one's θ; a planar stage in
        minimal coordinates (``extra['layout']``) as the full planar model's (:func:`mbs_models.planar_minimal.
        expand_states`: the carrier centred, the planets at their pin points)."""
        angles, speeds = self._recorded(mbs)
        q, v = np.column_stack([a[:, 1:] for a in angles]), np.column_stack([s[:, 1:] for s in speeds])
        if self.extra.get("layout"):
            from .planar_minimal import expand_states
            q, v = expand_states(self.gearbox, self.extra["layout"], q, v)
        return angles[0][:, 0], q, v

    def _recorded(self, mbs) -> tuple[list, list]:
        """The node sensors' stored data (angle sensors, speed sensors), read once per solved ``mbs`` (the
        post-processing asks several times: 0.1 s a read on a full case); ``mbs.systemData.GetTime()`` tells
        a later solve apart."""
        if not self.sensor_angles:
            raise ParameterError("node_sensors", False, "the stage was built without node sensors")
        stamp = (id(mbs), float(mbs.systemData.GetTime()))
        cached = self.extra.get("_recorded")
        if cached is not None and cached[0] == stamp:
            return cached[1]
        out = ([mbs.GetSensorStoredData(s) for s in self.sensor_angles],
               [mbs.GetSensorStoredData(s) for s in self.sensor_speeds])
        self.extra["_recorded"] = (stamp, out)
        return out

    def absolute(self, t: float, coordinate: float, velocity: float, index: int) -> tuple[float, float]:
        """Absolute angle [rad] and speed [rad/s] of coordinate ``index`` from its node's values at time t."""
        if not self.reference_speeds:
            return coordinate, velocity
        ref = self.reference_speeds[index]
        return coordinate + ref * t, velocity + ref

    def mesh_history(self, mbs) -> MeshHistory:
        """Every mesh's deflection and force over the run, from the node sensors (no mesh sensors needed)."""
        if self.fidelity == "planar":
            from .kinematics import planar_mesh_deflections_and_forces
            if not self.sensor_angles:
                raise ParameterError("node_sensors", False, "the stage was built without node sensors")
            t, q, w = self.node_states(mbs)
            return planar_mesh_deflections_and_forces(self.law, q, w, t)
        t, q, w = self.coordinates(mbs)
        kern = self.extra.get("kernels")
        if kern is not None and compiles_series(kern.backend):  # compiled kernels ran: the compiled history too
            from .kernel_history import compiled_mesh_history
            history = compiled_mesh_history(self.law, self.reference_speeds, self.node_ring is not None, t,
                                            *self.extra["_deviations"])
            if history is not None:
                return history
        return mesh_deflections_and_forces(self.law, q, w, t)

    def kinetic_energy(self, speeds: np.ndarray) -> np.ndarray:
        """Kinetic energy [J] of the torsional stage from speeds (samples, coordinates)."""
        w = np.atleast_2d(speeds)
        n = self.law.number_of_planets
        e = 0.5 * (self.inertia_sun * w[:, 0] ** 2 + self.inertia_carrier * w[:, 1] ** 2
                   + self.inertia_planet * np.sum(w[:, 2:2 + n] ** 2, axis=1))
        if self.node_ring is not None:
            e += 0.5 * self.inertia_ring * w[:, 2 + n] ** 2
        return e

