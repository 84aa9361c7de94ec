"""The drive train of docs/model.md sections 1, 5 and 10: a drive on the gearbox's input, the gearbox (a chain
of stages; the paper's single planetary stage is a chain of one), the generator on its output, all in one
Exudyn system and integrated monolithically.

:func:`add_drivetrain` is the one builder of every run. It builds into a caller's ``mbs`` (Exudyn style) from
replaceable pieces: the gearbox (:func:`mbs_models.gearbox.add_gearbox`, each stage by its own type), the
generator (:func:`coupling.generator.add_generator`) and a drive (:class:`coupling.drives.Drive`: a constant
torque, a wind rotor, a user's own). The start is the drive's operating point: speeds from the balance of
drive and generator torque (equivalent circuit) and the gear ratio, static mesh deflections and shaft twists,
and the abc fluxes of that steady state.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import exudyn as exu
import exudyn.itemInterface as eii

from electrical.steady_state import SteadyState, initial_fluxes
from mbs_models.faults import chain_fault_modifiers
from mbs_models.gearbox import GearboxItems, add_gearbox, add_rotor_behind_shaft, as_chain, model_of
from mbs_models.planar import note_planar_build, planar_model
from mbs_models.shaft import ShaftItems
from mbs_models.validation import ParameterError

from .drives import ConstantTorqueDrive, Drive, DriveStart, OperatingPoint, drive_from_parameters  # noqa: F401
from .generator import GeneratorItems, add_generator, add_machine_connector
from .parameters import DrivetrainParameters
from .protocol import RunProtocol
from .rotor_circuits import RotorCircuitRun, chain_pre_steps
from .solver_settings import flux_form_chosen, flux_integration_state


def add_generator_friction(mbs: exu.MainSystem, friction: float, marker_ground: int, rotor_marker: int,
                           reference_speed: float = 0.0) -> int | None:
    """The rotor's viscous friction −f ω [N·m] (f [N·m·s/rad]) as a damper to ground, or None for f = 0. With a
    reference motion the coordinate is a deviation: −f(q̇ + Ω) is a damper on q̇ plus a constant −f Ω."""
    if friction <= 0.0:
        return None
    connector = int(mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamper(
        name="generator_friction", markerNumbers=[marker_ground, rotor_marker], stiffness=0.0, damping=friction)))
    if reference_speed:
        mbs.AddLoad(eii.LoadCoordinate(name="generator_friction_reference", markerNumber=rotor_marker,
                                       load=-friction * reference_speed))
    return connector


def drive_and_operating_point(params: DrivetrainParameters, protocol: RunProtocol, drive: Drive | None = None,
                              rotor_circuit: RotorCircuitRun | None = None) -> tuple[Drive, OperatingPoint]:
    """The run's drive (the given one, or the parameters' at the protocol's load level) and its operating point
    (:meth:`coupling.drives.Drive.operating_point`): the start of every run. A load the generator cannot carry
    is refused with the load level."""
    drive = drive if drive is not None else drive_from_parameters(params, protocol.load, protocol.total_time)
    if not isinstance(drive, ConstantTorqueDrive) and protocol.load != 1.0:
        raise ParameterError("load", protocol.load, "the drive is not a constant torque (its torque follows from "
                                                    "its own input, e.g. the wind): leave the load level at 1")
    if rotor_circuit is not None and rotor_circuit.kind != "shorted":  # its own start and refusals (model.md 13)
        return drive, rotor_circuit.operating_point(drive)
    try:
        return drive, drive.operating_point(params)
    except ParameterError as error:
        if not isinstance(drive, ConstantTorqueDrive):
            raise
        raise ParameterError("load", protocol.load, f"the generator cannot carry this load: {error.rule}") from None


@dataclass(frozen=True)
class DrivetrainItems:
    """What :func:`add_drivetrain` added: the gearbox's items (``gearbox.stage_1`` ...), the generator, the
    drive's load on the first stage's input member, a sensor on the six fluxes, the steady state it started
    from, and the generator rotor (the last output member, or its own body behind the output shaft)."""

    gearbox: GearboxItems
    generator: GeneratorItems
    drive_load: int
    flux_sensor: int
    friction_connector: int | None
    start: SteadyState
    input_torque: float  # N m on the first stage's input member (a single stage: the carrier torque)
    rotor_node: int
    rotor_coordinate: int
    rotor_reference_speed: float  # Ω of the rotor coordinate's reference motion (0: absolute angle)
    shaft: ShaftItems | None = None
    rotor_sensors: tuple[int, int] | None = None  # angle and speed of a rotor behind a shaft
    jacobian_per_step: bool = False  # the fast path is in use: the solver should update the Jacobian each step
    # per stage: {member: ((force sensor, deflection sensor) per connector)} of its elastic bearings
    bearing_sensors: tuple[dict, ...] = field(default_factory=tuple)
    drive: Drive | None = None
    operating_point: OperatingPoint | None = None
    rotor_circuit: RotorCircuitRun | None = None   # the rotor terminals' element (docs/model.md section 14)
    # a planar run: how it was built (mbs_models.planar.planar_model: 'planar', or 'torsional' in minimal
    # coordinates when every support is rigid); None for a torsional run
    planar_model: dict | None = None
    pre_step: object = None   # f(mbs, t) before each step: the rotor circuit's samples, then the generator's own

    @property
    def stage(self):
        """The first stage's items (the only stage of the paper's gearbox)."""
        return self.gearbox.stages[0]

    @property
    def carrier_torque(self) -> float:
        """The drive's torque on the first stage's input [N·m] (the carrier of the paper's stage)."""
        return self.input_torque


def mesh_waveform(params: DrivetrainParameters, protocol: RunProtocol) -> str | None:
    """The stiffness waveform a run asks for: 'constant' (ε K_min) for ``stiffness='constant'``, else None (each
    stage's own)."""
    return "constant" if protocol.stiffness == "constant" else None


def uses_fast_path(protocol: RunProtocol, fidelity: str) -> bool:
    """Whether ``protocol.solver_profile == 'fast'`` takes effect: the analytic mesh Jacobian exists for the
    torsional stages only, and the 'matrix' flux equations hold the rotor angle over a step, which suits
    the implicit solver (one evaluation per step) but not the four stages of RK44."""
    return protocol.solver_profile == "fast" and fidelity == "torsional" and protocol.solver == "generalized_alpha"


def add_drivetrain(mbs: exu.MainSystem, params: DrivetrainParameters, protocol: RunProtocol,
                   drive: Drive | None = None, fidelity: str = "torsional", mesh_stiffness=None,
                   mesh_modifiers: dict | None = None, reduce_rigid_supports: bool = True) -> DrivetrainItems:
    """Add drive + gearbox + generator to ``mbs``, started in the steady state of ``protocol.load``
    (docs/model.md sections 5, 6 and 10): the generator's speed for the drive's torque T_in / r (r the overall
    kinematic ratio, lossless), every member's rigid speed, every mesh's static deflection and every shaft's
    twist. Call ``mbs.Assemble()`` afterwards.

    mesh_stiffness : a user's mesh stiffness law instead of the stages' named waveforms: a callable k(x) [N/m]
        of the mesh phase x [cycles] or a stiffness object of :mod:`mbs_models.mesh_law`, for every mesh (a
        planetary stage also takes ``{"sp": ..., "rp": ...}``; it runs on the plain-Python path, see
        examples/user_mesh_law.py)
    mesh_modifiers : the caller's fault modifiers per stage number ``{K: {mesh key: [...]}}``, or for a
        gearbox of one stage its ``{(planet, 'sp'|'rp'): [...]}`` (:mod:`mbs_models.mesh_law`); the
        configuration's faults (``params.faults``, each on the stage its ``stage`` key names) follow them
    reduce_rigid_supports : a planar run whose supports are all rigid is built in minimal coordinates, the
        rotations alone (the same model: :func:`mbs_models.planar.planar_model`); False keeps every member's
        translation coordinates and the rigid supports as constraints
    """
    gen, grid = params.generator, params.grid
    chain = as_chain(params.gearbox)
    mesh_modifiers = _per_stage(mesh_modifiers, chain)
    mesh_modifiers = merge_stage_modifiers(mesh_modifiers, chain_fault_modifiers(params.faults, chain, fidelity))
    planar = None
    if fidelity == "planar":
        planar = planar_model([model_of(stage) for stage in chain.stages], reduce=reduce_rigid_supports)
        fidelity = planar["model"]  # from here on: the model that is built
    # the drive's operating point: its torque on the first input through the chain balances the generator's
    rotor_circuit = RotorCircuitRun(params)
    drive, point = drive_and_operating_point(params, protocol, drive, rotor_circuit)
    input_torque, start = point.carrier_torque, point.generator
    shaft_torque = input_torque / chain.kinematic_ratio
    input_speed = start.speed / chain.kinematic_ratio
    reference_motion = protocol.reference_motion and fidelity == "torsional"
    fast = uses_fast_path(protocol, fidelity)
    shaft = chain.output_shaft
    # the planar stages (absolute angles) take their force kernels when the fast profile is asked for
    kernels = protocol.kernels if fast or (fidelity == "planar" and protocol.solver_profile == "fast") else None
    items = add_gearbox(mbs, chain, fidelity=fidelity, input_speed=input_speed, input_torque=input_torque,
                        output_extra_inertia=gen.rotor_inertia if shaft is None else 0.0,
                        waveform=mesh_waveform(params, protocol), reference_motion=reference_motion,
                        analytic_jacobian=fast, modifiers=mesh_modifiers or None, kernels=kernels,
                        stiffness=None if protocol.stiffness == "constant" else mesh_stiffness,
                        minimal_coordinates=planar is not None and reduce_rigid_supports)
    models = items.models
    if planar is not None:  # what the build did with the bearings (the run's metadata)
        planar = note_planar_build(planar, items.stages)
    rotor_node, rotor_marker, shaft_items, rotor_sensors = items.output_node, items.output_marker, None, None
    if shaft is not None:
        # the rotor follows the output's convention: a deviation from the same Ω t with a reference motion, so
        # the shaft spring acts on the true twist either way
        out_angle = float(mbs.GetNodeParameter(items.output_node, "initialCoordinates")[-1])
        rotor_node, rotor_marker, shaft_items = add_rotor_behind_shaft(
            mbs, items.output_marker, shaft, gen.rotor_inertia, out_angle, 0.0 if reference_motion else start.speed,
            shaft_torque)
        rotor_sensors = tuple(int(mbs.AddSensor(eii.SensorNode(nodeNumber=rotor_node, outputVariableType=kind,
                                                               storeInternal=True, writeToFile=False)))
                              for kind in (exu.OutputVariableType.Coordinates, exu.OutputVariableType.Coordinates_t))
    # the rotation is the node's last coordinate: Node1D θ, or NodeRigidBody2D (x, y, θ) of a planar member
    rotor_coordinate = len(mbs.GetNodeParameter(rotor_node, "initialCoordinates")) - 1
    rotor_angle = float(mbs.GetNodeParameter(rotor_node, "initialCoordinates")[rotor_coordinate])
    fluxes = initial_fluxes(gen, grid, start, rotor_angle=rotor_angle)
    last_model, last_items = models[-1], items.stages[-1]
    # The fast path applies T_em in the last stage's mesh connector call where that stage can (the sun of a
    # planetary stage); a rotor behind a shaft is not one of its nodes, so it keeps the LoadCoordinate.
    # The fluxes inside a generated kernel (coupling.solver_settings): the last stage's mesh kernel where it can
    # carry them (the sun of a planetary stage), else a machine connector of their own on a Node1D rotor
    in_kernel = flux_form_chosen(protocol, fidelity) and (fast or fidelity == "planar") and protocol.kernels != "none"
    carry = in_kernel and shaft is None and getattr(last_model, "can_carry_fluxes", lambda _: False)(last_items)
    own = in_kernel and not carry and rotor_coordinate == 0
    in_kernel = carry or own
    # the flux equations as dψ/dt = A(θ)ψ + b(t), set once a step, wherever the fast profile runs the implicit
    # solver: the planar stages too (their user-function form costs about ten Python calls a step)
    matrix_fluxes = fast or (fidelity == "planar" and protocol.solver_profile == "fast"
                             and protocol.solver == "generalized_alpha")
    # T_em in the mesh connector's call there too (a planar stage on kernels: no load user function)
    fuse = matrix_fluxes and shaft is None and last_model.can_fuse_output_torque(last_items) and not in_kernel
    generator = add_generator(mbs, rotor_circuit.machine, grid, rotor_node, rotor_coordinate, initial_fluxes=fluxes,
                              time_step=protocol.step, rotor_voltage=rotor_circuit.voltage,
                              sensors=False, rotor_reference_speed=items.output_reference_speed,
                              torque_load=not (fuse or in_kernel),
                              flux_equations="kernel" if in_kernel else "matrix" if matrix_fluxes else "user_function",
                              rotor_state=last_model.last_call(last_items) if fuse else None,
                              kernels=protocol.kernels if matrix_fluxes and protocol.kernels != "none" else None,
                              # in the kernel: ψ by the trapezoidal rule, the mechanics damped by the run's ρ∞
                              flux_state=flux_integration_state(protocol) if in_kernel else None)
    sampler = rotor_circuit.attach(mbs, generator, start, protocol.step, 0.0, rotor_angle)
    if carry:
        last_model.carry_fluxes(mbs, last_items, generator)
    elif own:
        add_machine_connector(mbs, generator, protocol.kernels)
    elif fuse:
        last_model.fuse_output_torque(mbs, last_items, generator.torque, generator.torque_description,
                                      generator.flux_node)
    drive_load = drive.add_to(mbs, items.input_marker,
                              DriveStart(input_speed, input_torque, items.input_reference_speed))
    friction = add_generator_friction(mbs, gen.friction, items.marker_ground, rotor_marker,
                                      items.output_reference_speed)
    flux_sensor = int(mbs.AddSensor(eii.SensorNode(nodeNumber=generator.flux_node,
                                                   outputVariableType=generator.flux_output,
                                                   storeInternal=True, writeToFile=False)))
    bearing_sensors = tuple(model.add_record_sensors(mbs, st) for model, st in zip(models, items.stages))
    return DrivetrainItems(gearbox=items, generator=generator, drive_load=drive_load, flux_sensor=flux_sensor,
                           friction_connector=friction, start=start, input_torque=input_torque, drive=drive,
                           operating_point=point, rotor_node=rotor_node, rotor_coordinate=rotor_coordinate,
                           rotor_reference_speed=items.output_reference_speed, shaft=shaft_items,
                           rotor_sensors=rotor_sensors, jacobian_per_step=fast, bearing_sensors=bearing_sensors,
                           rotor_circuit=rotor_circuit, pre_step=chain_pre_steps(sampler, generator.pre_step),
                           planar_model=planar)


def _per_stage(modifiers: dict | None, chain) -> dict:
    """A caller's modifiers per stage number: a single stage's ``{(planet, mesh): [...]}`` is stage 1's."""
    if not modifiers:
        return {}
    if all(isinstance(k, int) and not isinstance(k, bool) for k in modifiers):
        return dict(modifiers)
    if len(chain.stages) != 1:
        raise ParameterError("mesh_modifiers", sorted(map(str, modifiers)), "a chain takes modifiers per stage "
                             "number: {K: {mesh key: [modifiers]}}")
    return {1: dict(modifiers)}


def merge_stage_modifiers(*parts: dict) -> dict:
    """Fault modifiers per stage number, several sources in order, merged mesh by mesh
    ({mesh key: [...]}, lists concatenated). Stages whose merged modifiers are empty are left out."""
    out: dict = {}
    for part in parts:
        for number, value in part.items():
            if isinstance(value, (list, tuple)):  # a parallel pair's list: its one mesh
                value = {"pair": list(value)}
            if not isinstance(value, dict):
                raise ParameterError(f"mesh_modifiers[{number}]", value, "must be {mesh key: [modifiers]}")
            stage = out.setdefault(number, {})
            for mesh, mods in value.items():
                stage[mesh] = list(stage.get(mesh, [])) + list(mods)
    return {k: {m: v for m, v in meshes.items() if v} for k, meshes in out.items()
            if any(meshes.values())}
