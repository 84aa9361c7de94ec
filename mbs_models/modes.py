"""Natural frequencies and mode shapes of a planetary stage linearised about rest (mean mesh stiffness).

The stage is built in an Exudyn ``mbs`` with :func:`mbs_models.stage.add_planetary_stage` (constant stiffness
ε K_min, no transmission error, no damping) and Exudyn's ``ComputeODE2Eigenvalues`` (exudyn.solver, dense)
gives ω² from the stiffness and mass matrices it assembles, including the mesh user functions' numerical
Jacobian. Mode types after Lin and Parker (J. Vib. Acoust. 1999): 'rigid' (ω = 0), 'planet' (the central
members do not move), 'rotational' (central members only rotate), 'translational' (central members only
translate), 'mixed' otherwise (e.g. unequal planet spacing).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kinematics import FIDELITIES
from .parameters import GearboxParameters, Shaft
from .validation import ParameterError, require_choice, require_positive

MODE_TYPES = ("rigid", "rotational", "translational", "planet", "mixed")


@dataclass(frozen=True)
class StageModes:
    """Modes of a stage, ascending. natural_frequencies_hz [Hz] (rigid-body modes as 0), mode_shapes
    (coordinates × modes, columns mass-normalised by Exudyn's solver), coordinate_names in the system's
    ODE2 order, mode_types one of MODE_TYPES per mode."""

    fidelity: str
    natural_frequencies_hz: tuple[float, ...]
    mode_types: tuple[str, ...]
    mode_shapes: np.ndarray
    coordinate_names: tuple[str, ...]

    def as_dict(self) -> dict:
        return {"fidelity": self.fidelity, "natural_frequencies_hz": list(self.natural_frequencies_hz),
                "mode_types": list(self.mode_types), "coordinates": list(self.coordinate_names)}


def stage_modes(gearbox: GearboxParameters, fidelity: str = "torsional", sun_extra_inertia: float = 0.0,
                carrier_extra_inertia: float = 0.0, fixed: tuple[str, ...] = (),
                rigid_tolerance: float = 1e-8, shaft: Shaft | None = None, rotor_inertia: float = 0.0) -> StageModes:
    """Natural frequencies [Hz] and mode shapes of ``gearbox`` about rest with the mean mesh stiffness.

    sun_extra_inertia, carrier_extra_inertia : inertia lumped into the sun / carrier [kg·m²]
    fixed : members held still for the analysis ('sun', 'carrier'): their coordinates are removed
        (Exudyn's constrainedCoordinates)
    rigid_tolerance : ω² below this fraction of the largest ω² is a rigid-body mode, reported as 0 Hz
    shaft, rotor_inertia : an output shaft (e.g. ``gearbox.output_shaft``) from the sun to a rotor of its own
        of inertia J [kg·m²] (the generator rotor: pass its number, this package knows no generator).
        The shaft is a torsional spring k [N·m/rad] (its damping is left out, as the meshes'); its inertia
        goes half to each end ('ends') or to a middle body joined by springs 2k ('body'), as in a run
        (:func:`mbs_models.shaft.add_shaft`). The rotor is coordinate 'rotor.theta', a middle body
        'shaft.theta'.
    """
    import exudyn as exu
    from exudyn.solver import ComputeODE2Eigenvalues

    from .stage import add_planetary_stage
    require_choice("fidelity", fidelity, FIDELITIES)
    for name in fixed:
        require_choice("fixed", name, ("sun", "carrier"))
    if shaft is not None:
        if not isinstance(shaft, Shaft):
            raise ParameterError("shaft", shaft, "must be a Shaft (e.g. gearbox.output_shaft)")
        require_positive("rotor_inertia", rotor_inertia)
        if shaft.inertia_model == "ends":  # half on each end: the sun's half joins its inertia
            sun_extra_inertia += 0.5 * shaft.inertia
    elif rotor_inertia != 0.0:
        raise ParameterError("rotor_inertia", rotor_inertia, "needs a shaft; without one, lump the rotor into "
                             "the sun with sun_extra_inertia")
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    items = add_planetary_stage(mbs, gearbox, fidelity=fidelity, sun_extra_inertia=sun_extra_inertia,
                                carrier_extra_inertia=carrier_extra_inertia, waveform="constant",
                                transmission_error=False, damping=False, mesh_sensors="none", node_sensors=False)
    extra_nodes: list[tuple[str, int]] = []
    if shaft is not None:
        extra_nodes = _add_rotor_behind_shaft(mbs, items, shaft, rotor_inertia)
    mbs.Assemble()
    names, groups = _coordinate_names(mbs, items, extra_nodes)
    drop = [i for i, nm in enumerate(names) if any(nm == f"{f}.theta" for f in fixed)]
    settings = _quiet_settings()
    keep = [i for i in range(len(names)) if i not in drop]
    mass_matrix, stiffness, constraints = system_matrices(mbs)
    if drop or constraints.shape[0]:
        # Exudyn 1.13's ComputeODE2Eigenvalues returns no eigenvectors with constrainedCoordinates or with
        # algebraic constraints (rigid joints of the planar model): project Exudyn's own mass and stiffness
        # matrices onto the constraints' null space and solve the same symmetric problem with scipy
        from scipy.linalg import eigh, null_space
        basis = np.eye(len(keep))
        if constraints.shape[0]:
            basis = null_space(constraints[:, keep])
        m_r = basis.T @ mass_matrix[np.ix_(keep, keep)] @ basis
        k_r = basis.T @ stiffness[np.ix_(keep, keep)] @ basis
        values, reduced = eigh(0.5 * (k_r + k_r.T), 0.5 * (m_r + m_r.T))
        values = np.abs(values)
        vectors = basis @ reduced
    else:
        values, vectors = ComputeODE2Eigenvalues(mbs, settings, useAbsoluteValues=True)
    values = np.asarray(values, dtype=float)
    vectors = np.asarray(vectors, dtype=float)
    names = tuple(names[i] for i in keep)
    groups = [groups[i] for i in keep]
    order = np.argsort(values)
    values, vectors = values[order], vectors[:, order]
    top = float(values.max()) if values.size else 0.0
    freqs = []
    for lam in values:
        freqs.append(0.0 if lam <= rigid_tolerance * top else math.sqrt(lam) / (2.0 * math.pi))
    mass = np.diag(mass_matrix)[keep]
    types = tuple(_classify(vectors[:, j], mass, groups, freqs[j] == 0.0) for j in range(values.size))
    return StageModes(fidelity, tuple(freqs), types, vectors, names)


def _add_rotor_behind_shaft(mbs, items, shaft: Shaft, rotor_inertia: float) -> list[tuple[str, int]]:
    """A rotor (Node1D + ObjectRotationalMass1D) joined to the sun's rotation by ``shaft``; returns the
    added rotation nodes with their names."""
    import dataclasses

    from exudyn.itemInterface import MarkerNodeCoordinate, Node1D, ObjectRotationalMass1D

    from .shaft import add_shaft
    j_rotor = rotor_inertia + (0.5 * shaft.inertia if shaft.inertia_model == "ends" else 0.0)
    node = mbs.AddNode(Node1D(name="rotor", referenceCoordinates=[0.0], initialCoordinates=[0.0],
                              initialVelocities=[0.0]))
    mbs.AddObject(ObjectRotationalMass1D(name="rotor_body", nodeNumber=node, inertia=j_rotor))
    marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    # the ends' halves are already in the sun and the rotor (the planar sun is no Node1D for add_shaft)
    spring = dataclasses.replace(shaft, inertia=0.0) if shaft.inertia_model == "ends" else shaft
    added = add_shaft(mbs, items.marker_sun, marker, spring, sensor=False)
    nodes = [("rotor", node)]
    if added.node_middle is not None:
        nodes.append(("shaft", added.node_middle))
    return nodes


def _coordinate_names(mbs, items, extra_nodes=()) -> tuple[list[str], list[str]]:
    """Names ('sun.theta', 'planet1.x', ...) and groups ('central_rotation', 'central_translation',
    'planet') of the ODE2 coordinates, in the system's order. ``extra_nodes`` (name, node) are rotations on
    the sun's axis (a rotor behind a shaft): 'central_rotation'."""
    size = mbs.systemData.ODE2Size()
    names = [f"q{i}" for i in range(size)]
    groups = ["other"] * size
    members = [("sun", items.node_sun, "central"), ("carrier", items.node_carrier, "central")]
    members += [(f"planet{i}", nd, "planet") for i, nd in enumerate(items.node_planets)]
    if items.node_ring is not None:
        members.append(("ring", items.node_ring, "central"))
    members += [(name, node, "central") for name, node in extra_nodes]
    for label, node, kind in members:
        start = mbs.GetNodeODE2Index(node)
        count = len(np.ravel(mbs.GetNodeOutput(node, _exu_coordinates())))
        local = ["theta"] if count == 1 else ["x", "y", "theta"]
        for k, c in enumerate(local):
            names[start + k] = f"{label}.{c}"
            if kind == "planet":
                groups[start + k] = "planet"
            else:
                groups[start + k] = "central_rotation" if c == "theta" else "central_translation"
    return names, groups


def _exu_coordinates():
    import exudyn as exu
    return exu.OutputVariableType.Coordinates


def _quiet_settings():
    import exudyn as exu
    settings = exu.SimulationSettings()
    settings.solution.file.write = False
    settings.staticSolver.verboseMode = 0  # the solver banner would land in the CLI's JSON output
    settings.timeIntegration.verboseMode = 0
    return settings


def system_matrices(mbs, with_damping: bool = False) -> tuple[np.ndarray, ...]:
    """Mass, (symmetrised) stiffness and constraint Jacobian ∂g/∂q of the ODE2 part, obtained as
    exudyn.solver.ComputeODE2Eigenvalues obtains them (static solver, numerical Jacobian of user functions);
    with ``with_damping`` also the damping matrix −∂f/∂q̇ (not symmetrised) as a fourth item."""
    import exudyn as exu
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, _quiet_settings())
    n, n1, nae = solver.GetODE2size(), solver.GetODE1size(), solver.GetAEsize()
    solver.ComputeMassMatrix(mbs)
    mass = np.asarray(solver.GetSystemMassMatrix())[:n, :n].copy()
    damping = None
    if with_damping:
        solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=0, scalarFactor_ODE2_t=-1, scalarFactor_ODE1=0)
        damping = np.asarray(solver.GetSystemJacobian())[:n, :n].copy()
    solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=-1, scalarFactor_ODE2_t=0, scalarFactor_ODE1=0)
    if nae:
        solver.ComputeJacobianAE(mbs, scalarFactor_ODE2=1.0, scalarFactor_ODE2_t=0.0, scalarFactor_ODE1=0.0,
                                 velocityLevel=False)
    jac = np.asarray(solver.GetSystemJacobian())
    stiffness = jac[:n, :n]
    constraints = jac[n + n1:n + n1 + nae, :n] if nae else np.zeros((0, n))
    if with_damping:
        return mass, 0.5 * (stiffness + stiffness.T), constraints, damping
    return mass, 0.5 * (stiffness + stiffness.T), constraints


def _classify(shape: np.ndarray, mass: np.ndarray, groups: list[str], rigid: bool) -> str:
    if rigid:
        return "rigid"
    energy = mass * shape ** 2
    total = float(energy.sum()) or 1.0
    share = {g: float(energy[[i for i, x in enumerate(groups) if x == g]].sum()) / total
             for g in ("central_rotation", "central_translation", "planet")}
    small = 1e-6
    if share["central_rotation"] < small and share["central_translation"] < small:
        return "planet"
    if share["central_translation"] < small:
        return "rotational"
    if share["central_rotation"] < small:
        return "translational"
    return "mixed"
