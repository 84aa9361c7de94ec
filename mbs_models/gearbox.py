"""A gearbox as a chain of stages with shafts between them, one ground for all (docs/model.md section 10).

A :class:`GearboxChain` holds stages in the order the power flows (rotor side first): planetary stages
(:class:`~mbs_models.stage_planetary.PlanetaryStageSpec`: a :class:`~mbs_models.parameters.GearboxParameters`
with its input and output members; ring fixed) and parallel stages
(:class:`~mbs_models.parallel.ParallelStageParameters`). Every gearbox is a chain: the paper's single stage is
a chain of one (:func:`as_chain`). Each stage's ``output_shaft`` joins its output member to the next stage's
input member (or, for the last stage, to the generator rotor); None is a rigid coupling
(ObjectConnectorCoordinate, or a parallel stage sitting directly on the previous output node).

The stage protocol
------------------
A stage's parameters give ``model()``, the object that answers for its type (one module per type:
:mod:`mbs_models.stage_planetary`, :mod:`mbs_models.stage_parallel`; :data:`STAGE_TYPES` finds them by their
``type`` key). Nothing outside those modules asks what type a stage is. The protocol:

* ``ratio``, ``kinematic_ratio``: ω_out/ω_in from the teeth and at zero deflection (base radii);
* ``static_state(input_speed, input_torque)``, ``rigid_speeds(input_speed)``, ``mesh_frequency(input_speed)``,
  ``describe(state)``, ``check_time_step(step, input_speed, waveform)``, ``frequencies(speeds)`` (eq. (25)'s set,
  or None), ``scaled_mesh_stiffness(factor)`` (the stage with its meshes stiffer: the step rule's excitation);
* ``add_to(mbs, ground, input_node, input_speed, input_torque, fidelity, output_extra_inertia, modifiers,
  **options)`` → the stage's items; ``ports(items)`` → (input node, input marker, output node, output
  marker); ``end_columns()``, ``member_names(items)``, ``reference_speed(items, end)``,
  ``shift(mbs, items, Δ)``; ``fuse_output_torque(...)``, ``last_call(items)``, ``kernel_backend(items)``,
  ``add_record_sensors(mbs, items)``;
* the record: ``mean_speeds(items, mbs, start)``, ``lines(speeds, prefix, group, first, alone)``,
  ``record(mbs, items, first, bearing_sensors)`` → (series, metadata), ``law_is_healthy(items)``,
  ``stiffness_jump(mbs, items)`` (the diagnosis of a failed step);
* how faults apply to it: see :mod:`mbs_models.faults` (``fault_targets``).

The linearisation is the whole chain's (:func:`linearised_chain`, for :func:`chain_modes` and the step rule of
:mod:`mbs_models.step_accuracy`). Power is conserved in the static state:
T_out = T_in / kinematic_ratio. Speeds and angles of every member are positive in that member's own
direction of rotation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .kinematics import FIDELITIES
from .parallel import ParallelStageParameters
from .parameters import GearboxParameters, Shaft
from .stage_parallel import ParallelModel  # noqa: F401  (the protocol objects, importable from here)
from .stage_planetary import PLANETARY_ARRANGEMENTS, PlanetaryModel, PlanetaryStageSpec  # noqa: F401
from .validation import ParameterError, require_choice, require_finite, require_non_negative

# The stage types by their ``type`` key (``[[gearbox.stages]] type = ...``): the parameters' class, whose
# ``model()`` gives the protocol object. A new stage type registers here with :func:`register_stage_type`.
STAGE_TYPES: dict[str, type] = {}


def register_stage_type(cls: type) -> type:
    """Register a stage type's parameters class under its ``TYPE`` (it must give ``model()`` and
    ``output_shaft``); usable as a class decorator."""
    kind = getattr(cls, "TYPE", None)
    if not isinstance(kind, str) or not kind:
        raise ParameterError("TYPE", kind, "a stage type needs a TYPE string")
    STAGE_TYPES[kind] = cls
    return cls


register_stage_type(PlanetaryStageSpec)
register_stage_type(ParallelStageParameters)

StageParameters = Any  # an instance of a class in STAGE_TYPES


def stage_type(stage: StageParameters) -> str:
    """The stage's ``type`` key ('planetary', 'parallel', ...)."""
    return type(stage).TYPE


def model_of(stage: StageParameters):
    """The protocol object of a stage's parameters."""
    return stage.model()


@dataclass(frozen=True)
class GearboxChain:
    """Stages in the order of the power flow (rotor first). See the module text."""

    stages: tuple[StageParameters, ...]

    def __post_init__(self):
        object.__setattr__(self, "stages", tuple(self.stages))
        if not self.stages:
            raise ParameterError("stages", self.stages, "needs at least one stage")
        known = tuple(STAGE_TYPES.values())
        for i, s in enumerate(self.stages):
            if not isinstance(s, known):
                raise ParameterError(f"stages[{i}]", s, "must be a stage's parameters, one of: "
                                     + ", ".join(c.__name__ for c in known))

    @property
    def ratio(self) -> float:
        """Overall speed ratio ω_out/ω_in from the teeth (product of the stages')."""
        return float(np.prod([model_of(s).ratio for s in self.stages]))

    @property
    def kinematic_ratio(self) -> float:
        """Overall ω_out/ω_in at zero deflection (base radii)."""
        return float(np.prod([model_of(s).kinematic_ratio for s in self.stages]))

    @property
    def output_shaft(self) -> Shaft | None:
        """The shaft from the last stage to the generator."""
        return self.stages[-1].output_shaft

    def __len__(self) -> int:
        return len(self.stages)


def as_chain(gearbox: GearboxParameters | GearboxChain) -> GearboxChain:
    """A chain of one planetary stage (carrier in, sun out) for a single stage's parameters."""
    if isinstance(gearbox, GearboxChain):
        return gearbox
    return GearboxChain((PlanetaryStageSpec(gearbox),))


# ----------------------------------------------------------------------------------------- static state
@dataclass(frozen=True)
class ChainState:
    """The chain's steady state at an input speed and torque: per stage its static state, per shaft its
    twist [rad] (None: rigid), and the output speed [rad/s] and torque [N·m]."""

    stages: tuple[dict[str, Any], ...]
    shaft_twists: tuple[float | None, ...]
    output_speed: float
    output_torque: float


def chain_static_state(chain: GearboxChain, input_speed: float, input_torque: float) -> ChainState:
    """Speeds (kinematic), torques (T_out = T_in / kinematic ratio, lossless), static mesh deflections of every
    mesh (mean stiffness) and shaft twists T/k of every stage's output shaft (the last one: to the generator)."""
    states, twists = [], []
    w, t = float(input_speed), float(input_torque)
    for stage in chain.stages:
        model = model_of(stage)
        s = model.static_state(w, t)
        states.append(s)
        w, t = s["output_speed_rad_s"], s["output_torque_Nm"]
        shaft = stage.output_shaft
        twists.append(None if shaft is None else t / shaft.torsional_stiffness)
    return ChainState(tuple(states), tuple(twists), w, t)


def chain_lines(chain: GearboxChain, input_speed: float, measured: list[dict[str, float]] | None = None):
    """Every stage's lines (:class:`~mbs_models.lines.LineSpec`): a chain of one keeps the single stage's names
    (f_sg, f_p, f_m, ...: the paper's), a longer chain names each stage's ``sK.`` with group ``stage_K``.
    ``measured``: per stage its mean speeds [rad/s] (the stage's ``mean_speeds``); else the rigid motion at
    ``input_speed`` on the first stage's input."""
    out, w = [], float(input_speed)
    alone = len(chain.stages) == 1
    for k, stage in enumerate(chain.stages, start=1):
        model = model_of(stage)
        speeds = measured[k - 1] if measured else model.rigid_speeds(w)
        if alone:
            out += model.lines(speeds, alone=True)
        else:
            out += model.lines(speeds, prefix=f"s{k}.", group=f"stage_{k}", first=(k == 1))
        w = speeds["input"] * model.kinematic_ratio
    return out


def stage_prefix(chain: GearboxChain, k: int, separator: str = ".") -> str:
    """The name prefix of stage k (1-based) in line names (``s2.``) and series (``s2_``, ``separator='_'``):
    '' for a chain of one, whose names stay those of the paper's single stage."""
    return "" if len(chain.stages) == 1 else f"s{k}{separator}"


# ----------------------------------------------------------------------------------------- Exudyn builder
@dataclass
class GearboxItems:
    """What :func:`add_gearbox` added. ``stages[k]`` are the items of stage k + 1 (also as attributes
    ``stage_1``, ``stage_2``, ...: PlanetaryStageItems or ParallelStageItems); ``shafts[k]`` the coupling
    after stage k + 1 towards the next stage (ShaftItems, the index of a rigid ObjectConnectorCoordinate, or
    None when the next stage sits on the output node; the last one is the caller's: the generator).
    ``input_marker``/``input_node``: the first stage's input member; ``output_*`` the last stage's output;
    ``input_reference_speed``/``output_reference_speed``: their reference motions' Ω [rad/s] (0 without)."""

    chain: GearboxChain
    stages: tuple[Any, ...]
    shafts: tuple[Any, ...]
    node_ground: int
    marker_ground: int
    input_node: int
    input_marker: int
    output_node: int
    output_marker: int
    output_reference_speed: float = 0.0
    state: ChainState | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    input_reference_speed: float = 0.0

    def __getattr__(self, name: str):
        if name.startswith("stage_") and name[6:].isdigit():
            k = int(name[6:])
            stages = self.__dict__.get("stages", ())
            if 1 <= k <= len(stages):
                return stages[k - 1]
        raise AttributeError(name)

    @property
    def models(self) -> list:
        """The stages' protocol objects, in order."""
        return [model_of(s) for s in self.chain.stages]


def add_gearbox(mbs, chain: GearboxChain | GearboxParameters, fidelity: str = "torsional", input_speed: float = 0.0,
                input_torque: float = 0.0, output_extra_inertia: float = 0.0, waveform: str | None = None,
                transmission_error: bool = True, damping: bool = True, node_sensors: bool = True,
                reference_motion: bool = False, analytic_jacobian: bool = False,
                ground: tuple[int, int] | None = None, name: str = "gearbox",
                modifiers: dict | None = None, kernels: str | None = None, stiffness=None,
                minimal_coordinates: bool = False) -> GearboxItems:
    """Add a chain of stages with their shafts to ``mbs``, one ground for all, started in the steady state
    of ``input_torque`` [N·m] on the first stage's input at ``input_speed`` [rad/s] (rigid motion plus the
    static mesh deflections and shaft twists of :func:`chain_static_state`).

    output_extra_inertia : [kg·m²] lumped into the last output member (the generator rotor when it has no
        shaft of its own)
    waveform, transmission_error, damping : as in :func:`mbs_models.stage.add_planetary_stage`, for all stages
    reference_motion, analytic_jacobian : torsional only, for all stages (see the stage builders)
    ground : (node, marker) of an existing ground; None adds one NodePointGround for the whole gearbox
    modifiers : fault modifiers (:mod:`mbs_models.mesh_law`) per stage, keyed by the stage's number K (1-based):
        per mesh ``{mesh key: [...]}`` (a planetary stage's keys are (planet, 'sp'|'rp'), a parallel stage's
        'pair'; :func:`mbs_models.faults.chain_fault_modifiers` gives them)
    kernels : the stages' kernel choice (None, 'numba', 'python', 'auto'; the stage builders)
    stiffness : a user's mesh stiffness law for every stage (a callable k(x) or a stiffness object;
        :func:`mbs_models.stage.add_planetary_stage`)
    minimal_coordinates : planar planetary stages whose carrier and pins are rigid carry the carrier's and the
        planets' rotations alone (:mod:`mbs_models.planar_minimal`)
    Returns :class:`GearboxItems`; items per stage as ``items.stage_1``, ``items.stage_2``, ...
    Call ``mbs.Assemble()`` after adding the rest (drive, generator).
    """
    from exudyn.itemInterface import MarkerNodeCoordinate, NodePointGround, ObjectConnectorCoordinate

    from .shaft import add_shaft
    chain = as_chain(chain)
    require_choice("fidelity", fidelity, FIDELITIES)
    require_finite("input_speed", input_speed)
    require_finite("input_torque", input_torque)
    require_non_negative("output_extra_inertia", output_extra_inertia)
    if fidelity == "planar" and (reference_motion or analytic_jacobian):
        raise ParameterError("reference_motion", True, "is available for fidelity = 'torsional' only")
    if ground is None:
        node_ground = mbs.AddNode(NodePointGround(name=f"{name}_ground"))
        marker_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node_ground, coordinate=0))
        ground = (node_ground, marker_ground)
    state = chain_static_state(chain, input_speed, input_torque)
    modifiers = check_chain_modifiers(chain, modifiers)
    options = {"waveform": waveform, "transmission_error": transmission_error, "damping": damping,
               "node_sensors": node_sensors, "reference_motion": reference_motion,
               "analytic_jacobian": analytic_jacobian}
    if kernels is not None:
        options["kernels"] = kernels
    if stiffness is not None:
        options["stiffness"] = stiffness
    if minimal_coordinates:  # planar stages whose supports allow it (mbs_models.planar_minimal)
        options["minimal_coordinates"] = True
    items_all, couplings = [], []
    prev = None  # (node, marker, angle) of the previous output, and its shaft
    last = len(chain.stages) - 1
    models = [model_of(s) for s in chain.stages]
    for k, (stage, model) in enumerate(zip(chain.stages, models)):
        s = state.stages[k]
        prefix = f"{name}_s{k + 1}" if last else "stage"
        extra_out = output_extra_inertia if (k == last and chain.output_shaft is None) else 0.0
        prev_shaft = chain.stages[k - 1].output_shaft if k > 0 else None
        attach = model.attaches and prev is not None and prev_shaft is None and fidelity == "torsional"
        items = model.add_to(mbs, ground, prev[0] if attach else None, s["input_speed_rad_s"], s["input_torque_Nm"],
                             fidelity=fidelity, output_extra_inertia=extra_out, name=prefix,
                             modifiers=modifiers.get(k + 1), **options)
        n_in, m_in, n_out, m_out = model.ports(items)
        if prev is not None:
            # put the input member where the previous output and the shaft's static twist want it
            twist = state.shaft_twists[k - 1] or 0.0
            angle_in = float(mbs.GetNodeParameter(n_in, "initialCoordinates")[-1])
            if not attach:
                model.shift(mbs, items, prev[2] - twist - angle_in)
            if prev_shaft is not None:
                couplings.append(add_shaft(mbs, prev[1], m_in, prev_shaft, sensor=False))
            elif attach:
                couplings.append(None)
            else:
                couplings.append(int(mbs.AddObject(ObjectConnectorCoordinate(
                    name=f"{prefix}_coupling", markerNumbers=[prev[1], m_in]))))
        else:
            first_in = (n_in, m_in)
        prev = (n_out, m_out, float(mbs.GetNodeParameter(n_out, "initialCoordinates")[-1]))
        items_all.append(items)
    in_ref = models[0].reference_speed(items_all[0], "input") if reference_motion else 0.0
    out_ref = models[-1].reference_speed(items_all[-1], "output") if reference_motion else 0.0
    return GearboxItems(chain=chain, stages=tuple(items_all), shafts=tuple(couplings), node_ground=ground[0],
                        marker_ground=ground[1], input_node=first_in[0], input_marker=first_in[1],
                        output_node=prev[0], output_marker=prev[1], output_reference_speed=out_ref, state=state,
                        input_reference_speed=in_ref)


def check_chain_modifiers(chain: GearboxChain, modifiers: dict | None) -> dict:
    """Refuse fault modifiers that name no stage (see :func:`add_gearbox`); a stage checks their meshes."""
    modifiers = dict(modifiers or {})
    for key, value in modifiers.items():
        if isinstance(key, bool) or not (isinstance(key, int) and 1 <= key <= len(chain.stages)):
            raise ParameterError("modifiers", key, f"keys are stage numbers 1..{len(chain.stages)}")
        if not isinstance(value, (dict, list, tuple)):
            raise ParameterError(f"modifiers[{key}]", value, "must be {mesh key: [modifiers]}")
    return modifiers


def add_rotor_behind_shaft(mbs, marker: int, shaft: Shaft, inertia: float, angle: float = 0.0, speed: float = 0.0,
                           torque: float = 0.0, name: str = "generator_rotor"):
    """A rotor (Node1D + ObjectRotationalMass1D of ``inertia`` [kg·m²]) behind ``shaft`` from the rotation
    coordinate ``marker`` (e.g. a gearbox's output member), started at the shaft's static twist under the
    transmitted ``torque`` [N·m]: θ_rotor = ``angle`` − T/k [rad], speed ``speed`` [rad/s]. The one builder of the
    generator rotor on its own body, used by runs and by the linearisation alike. Returns (node, marker,
    ShaftItems)."""
    from exudyn.itemInterface import MarkerNodeCoordinate, Node1D, ObjectRotationalMass1D

    from .shaft import add_shaft
    node = int(mbs.AddNode(Node1D(name=name, referenceCoordinates=[0.0],
                                  initialCoordinates=[angle - torque / shaft.torsional_stiffness],
                                  initialVelocities=[speed])))
    mbs.AddObject(ObjectRotationalMass1D(name=f"{name}_body", nodeNumber=node, inertia=inertia))
    rotor_marker = int(mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0)))
    return node, rotor_marker, add_shaft(mbs, marker, rotor_marker, shaft, sensor=False)


# ----------------------------------------------------------------------------------------- modes
@dataclass(frozen=True)
class ChainModes:
    """Natural frequencies [Hz] (ascending; rigid-body modes 0) and mode shapes of a chain about rest."""

    fidelity: str
    natural_frequencies_hz: tuple[float, ...]
    mode_shapes: np.ndarray
    coordinate_names: tuple[str, ...]

    def as_dict(self) -> dict:
        return {"fidelity": self.fidelity, "natural_frequencies_hz": list(self.natural_frequencies_hz),
                "coordinates": list(self.coordinate_names)}


@dataclass(frozen=True)
class LinearisedChain:
    """A chain built for linearisation (:func:`linearised_chain`): Exudyn's mass, stiffness (symmetrised) and,
    if asked, damping matrices over the ODE2 coordinates, the constraint Jacobian, the static coordinates, the
    index of the generator rotor's rotation coordinate (None without a generator) and the system (for names)."""

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray | None
    constraints: np.ndarray
    static_coordinates: np.ndarray
    rotor_coordinate: int | None
    mbs: Any


def linearised_chain(chain: GearboxChain, fidelity: str = "torsional", output_extra_inertia: float = 0.0,
                     generator_inertia: float | None = None, input_torque: float = 0.0,
                     damping: bool = False) -> LinearisedChain:
    """The chain about rest with every mesh at its mean stiffness (constant waveform, no TE), at the static
    deflection of ``input_torque`` [N·m] on the first input, as a run builds it: ``generator_inertia`` [kg·m²]
    lumped into the last output member or, where the last stage has an ``output_shaft``, a body of its own
    behind that shaft (:func:`add_rotor_behind_shaft`, coordinate ``generator_rotor.theta``);
    ``output_extra_inertia`` [kg·m²] lumped into the last output in any case. The one linearisation of the
    package: the modes (:func:`chain_modes`) and the step rule (:mod:`mbs_models.step_accuracy`) use it."""
    import exudyn as exu

    from .modes import system_matrices
    chain = as_chain(chain)
    mbs = exu.SystemContainer().AddSystem()
    behind_shaft = generator_inertia is not None and chain.output_shaft is not None
    lumped = output_extra_inertia + (generator_inertia if generator_inertia is not None and not behind_shaft else 0.0)
    items = add_gearbox(mbs, chain, fidelity=fidelity, input_torque=input_torque, output_extra_inertia=lumped,
                        waveform="constant", transmission_error=False, damping=damping, node_sensors=False)
    node = items.output_node if generator_inertia is not None else None
    if behind_shaft:  # the shaft's twist is no mesh deflection: its static value is left at 0
        node = add_rotor_behind_shaft(mbs, items.output_marker, chain.output_shaft, generator_inertia)[0]
    mbs.Assemble()
    q_static = np.asarray(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial), dtype=float)
    matrices = system_matrices(mbs, with_damping=damping)
    rotor = None
    if node is not None:  # the rotation is the node's last coordinate (Node1D θ, or (x, y, θ) of a planar member)
        rotor = mbs.GetNodeODE2Index(node) + len(np.ravel(mbs.GetNodeParameter(node, "referenceCoordinates"))) - 1
    return LinearisedChain(matrices[0], matrices[1], matrices[3] if damping else None, matrices[2], q_static, rotor,
                           mbs)


def chain_modes(chain: GearboxChain, fidelity: str = "torsional", output_extra_inertia: float = 0.0,
                rigid_tolerance: float = 1e-8, generator_inertia: float | None = None) -> ChainModes:
    """Modes of the chain linearised about rest with every mesh at its mean stiffness (constant waveform, no TE,
    no damping; :func:`linearised_chain`): Exudyn's assembled mass and stiffness matrices
    (:func:`mbs_models.modes.system_matrices`), projected on the null space of the constraints (rigid couplings,
    rigid bearings), then the symmetric problem K v = ω² M v.

    generator_inertia : the generator rotor [kg·m²] as a run has it: lumped into the last output member, or,
        where the last stage has an ``output_shaft``, a body of its own behind that shaft
        (:func:`add_rotor_behind_shaft`, coordinate ``generator_rotor.theta``). ``output_extra_inertia``
        [kg·m²] is lumped into the last output member in any case."""
    from scipy.linalg import eigh, null_space
    linear = linearised_chain(chain, fidelity, output_extra_inertia, generator_inertia)
    mass, stiffness, constraints = linear.mass, linear.stiffness, linear.constraints
    basis = null_space(constraints) if constraints.shape[0] else np.eye(mass.shape[0])
    m_r = basis.T @ mass @ basis
    k_r = basis.T @ stiffness @ basis
    values, reduced = eigh(0.5 * (k_r + k_r.T), 0.5 * (m_r + m_r.T))
    values = np.abs(values)
    order = np.argsort(values)
    values, vectors = values[order], (basis @ reduced)[:, order]
    top = float(values.max()) if values.size else 0.0
    freqs = tuple(0.0 if lam <= rigid_tolerance * top else math.sqrt(lam) / (2.0 * math.pi) for lam in values)
    names = tuple(_coordinate_names(linear.mbs))
    return ChainModes(fidelity, freqs, vectors, names)


def _coordinate_names(mbs) -> list[str]:
    names = [f"q{i}" for i in range(mbs.systemData.ODE2Size())]
    for node in range(mbs.systemData.NumberOfNodes()):
        data = mbs.GetNode(node)
        if data.get("nodeType") == "PointGround":
            continue
        start = mbs.GetNodeODE2Index(node)
        local = ["theta"] if data.get("nodeType") == "1D" else ["x", "y", "theta"]
        for k, c in enumerate(local):
            if start + k < len(names):
                names[start + k] = f"{data.get('name', node)}.{c}"
    return names


def describe_chain(chain: GearboxChain, input_speed: float, input_torque: float = 0.0) -> dict[str, Any]:
    """``ratio`` (overall, teeth), ``kinematic_ratio`` and ``stages``: per stage its ``type``, ``ratio``
    (ω_out/ω_in from teeth), ``f_m_hz`` at ``input_speed`` [rad/s] on the first stage, input/output members,
    speeds [rpm], torques [N·m], static mesh deflections [m] and contact ratios (the stage's ``describe``)."""
    state = chain_static_state(chain, input_speed, input_torque)
    rpm = 30.0 / math.pi
    stages = []
    for k, (stage, s) in enumerate(zip(chain.stages, state.stages), start=1):
        model = model_of(stage)
        entry = {"name": f"s{k}", "type": stage_type(stage), "ratio": model.ratio,
                 "kinematic_ratio": model.kinematic_ratio, "f_m_hz": model.mesh_frequency(s["input_speed_rad_s"]),
                 "input": s["input"], "output": s["output"], "input_speed_rpm": s["input_speed_rad_s"] * rpm,
                 "output_speed_rpm": s["output_speed_rad_s"] * rpm, "input_torque_Nm": s["input_torque_Nm"],
                 "output_torque_Nm": s["output_torque_Nm"], "mesh_force_N": s["mesh_force_N"],
                 "shaft_twist_rad": state.shaft_twists[k - 1]}
        entry.update(model.describe(s))
        stages.append(entry)
    return {"ratio": chain.ratio, "kinematic_ratio": chain.kinematic_ratio, "stages": stages,
            "output_speed_rpm": state.output_speed * rpm, "output_torque_Nm": state.output_torque}


def check_chain_time_step(chain: GearboxChain, step: float, input_speed: float, waveform: str | None = None,
                          steps_per_period: float | None = None) -> float:
    """Refuse a time step [s] too coarse for any stage (each stage's ``check_time_step``: the one rule of
    :func:`mbs_models.kinematics.check_time_step`, h_max = 1 / (steps_per_period · H · f_m)). Returns the
    smallest h_max; in a chain the error names the stage."""
    from .validation import require_positive
    step = require_positive("time_step", step)
    limit, w = math.inf, float(input_speed)
    for k, stage in enumerate(chain.stages, start=1):
        model = model_of(stage)
        try:
            limit = min(limit, model.check_time_step(step, w, waveform=waveform, steps_per_period=steps_per_period))
        except ParameterError as error:
            if len(chain.stages) == 1:
                raise
            raise ParameterError(error.path, error.value, f"stage s{k}: {error.rule}") from None
        w *= model.kinematic_ratio
    return limit
