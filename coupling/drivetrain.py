"""The drive train of SPEC.md sections 1 and 5: a drive on the carrier, the planetary stage, the generator
on the sun, all in one Exudyn system and integrated monolithically.

:func:`add_drivetrain` builds into a caller's ``mbs`` (Exudyn style) from three replaceable pieces: the
stage (:func:`mbs_models.stage.add_planetary_stage`), the generator (:func:`coupling.generator.add_generator`)
and a drive (anything with ``add_to(mbs, marker, carrier_speed)``; :class:`ConstantTorqueDrive` now, a
wind-speed driven rotor later). The start is the steady state of the load level: speeds from the
equivalent circuit and the gear ratio, static mesh deflections, and the abc fluxes of that steady state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import exudyn as exu
import exudyn.itemInterface as eii

from electrical.steady_state import SteadyState, initial_fluxes, speed_for_torque
from mbs_models.kinematics import carrier_speed_from_sun
from mbs_models.stage import PlanetaryStageItems, add_planetary_stage
from mbs_models.validation import ParameterError

from .describe import rated_carrier_torque
from .generator import GeneratorItems, add_generator
from .parameters import DrivetrainParameters
from .protocol import RunProtocol


class Drive(Protocol):
    """What drives the carrier. ``add_to`` adds its items acting on ``marker`` (the carrier's rotation
    coordinate) and returns the load or object index; ``mean_torque`` is the torque [N·m] it delivers in
    steady state at ``carrier_speed`` [rad/s] (used to start from the steady state)."""

    def add_to(self, mbs: exu.MainSystem, marker: int) -> int: ...

    def mean_torque(self, carrier_speed: float) -> float: ...


@dataclass(frozen=True)
class ConstantTorqueDrive:
    """A constant torque on the carrier [N·m] (the paper: wind speed constant, C_p at its optimum)."""

    torque: float

    def __post_init__(self):
        if not math.isfinite(self.torque):
            raise ParameterError("drive.torque", self.torque, "must be finite")

    def add_to(self, mbs: exu.MainSystem, marker: int) -> int:
        # A constant LoadCoordinate needs no user function: it costs nothing per step.
        return int(mbs.AddLoad(eii.LoadCoordinate(name="drive_torque", markerNumber=marker, load=self.torque)))

    def mean_torque(self, carrier_speed: float) -> float:
        return self.torque


def drive_for_load(params: DrivetrainParameters, load: float) -> ConstantTorqueDrive:
    """The constant carrier torque of a load level: load × rated generator torque × (rb_s + rb_r)/rb_s."""
    return ConstantTorqueDrive(load * rated_carrier_torque(params))


@dataclass(frozen=True)
class DrivetrainItems:
    """What :func:`add_drivetrain` added: the stage's and the generator's items, the drive's load, the
    steady state it started from, and a sensor on the six fluxes."""

    stage: PlanetaryStageItems
    generator: GeneratorItems
    drive_load: int
    flux_sensor: int
    friction_connector: int | None
    start: SteadyState
    carrier_torque: float


def mesh_waveform(params: DrivetrainParameters, protocol: RunProtocol) -> str:
    """The stiffness waveform a run uses: the gearbox's, or 'constant' (ε K_min) for ``stiffness='constant'``."""
    return "constant" if protocol.stiffness == "constant" else params.gearbox.mesh.waveform


def add_drivetrain(mbs: exu.MainSystem, params: DrivetrainParameters, protocol: RunProtocol,
                   drive: Drive | None = None, fidelity: str = "torsional") -> DrivetrainItems:
    """Add drive + planetary stage + generator on the sun to ``mbs``, started in the steady state of
    ``protocol.load`` (SPEC.md sections 5 and 6). Call ``mbs.Assemble()`` afterwards."""
    gen, grid, gb = params.generator, params.grid, params.gearbox
    drive = drive if drive is not None else drive_for_load(params, protocol.load)
    carrier_torque = drive.mean_torque(0.0)
    # In static equilibrium the sun delivers T_c rb_s/(rb_s + rb_r) to the generator.
    shaft_torque = carrier_torque * gb.sun.base_radius / (gb.sun.base_radius + gb.ring.base_radius)
    try:
        start = speed_for_torque(gen, grid, shaft_torque)
    except ParameterError as error:
        raise ParameterError("load", protocol.load, f"the generator cannot carry this load: {error.rule}") from None
    carrier_speed = carrier_speed_from_sun(gb, start.speed)
    stage = add_planetary_stage(mbs, gb, fidelity=fidelity, sun_extra_inertia=gen.rotor_inertia,
                                initial_carrier_speed=carrier_speed, preload_carrier_torque=carrier_torque,
                                waveform=mesh_waveform(params, protocol), mesh_sensors="none", node_sensors=True)
    sun_angle = float(mbs.GetNodeParameter(stage.node_sun, "initialCoordinates")[0])
    fluxes = initial_fluxes(gen, grid, start, rotor_angle=sun_angle)
    generator = add_generator(mbs, gen, grid, stage.node_sun, 0, initial_fluxes=fluxes, time_step=protocol.step,
                              sensors=False)
    drive_load = drive.add_to(mbs, stage.marker_carrier)
    friction = None
    if gen.friction > 0.0:
        friction = int(mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamper(
            name="generator_friction", markerNumbers=[stage.marker_ground, stage.marker_sun], stiffness=0.0,
            damping=gen.friction)))
    flux_sensor = int(mbs.AddSensor(eii.SensorNode(nodeNumber=generator.flux_node,
                                                   outputVariableType=exu.OutputVariableType.Coordinates,
                                                   storeInternal=True, writeToFile=False)))
    return DrivetrainItems(stage=stage, generator=generator, drive_load=drive_load, flux_sensor=flux_sensor,
                           friction_connector=friction, start=start, carrier_torque=carrier_torque)

