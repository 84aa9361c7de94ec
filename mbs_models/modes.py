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
from .parameters import GearboxParameters
from .validation import require_choice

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
                rigid_tolerance: float = 1e-8) -> StageModes:
    """Natural frequencies [Hz] and mode shapes of ``gearbox`` about rest with the mean mesh stiffness.

    fixed : members held still for the analysis ('sun', 'carrier'): their coordinates are removed
        (Exudyn's constrainedCoordinates)
    rigid_tolerance : ω² below this fraction of the largest ω² is a rigid-body mode, reported as 0 Hz
    """
    import exudyn as exu
    from exudyn.solver import ComputeODE2Eigenvalues

    from .stage import add_planetary_stage
    require_choice("fidelity", fidelity, FIDELITIES)
    for name in fixed:
        require_choice("fixed", name, ("sun", "carrier"))
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    items = add_planetary_stage(mbs, gearbox, fidelity=fidelity, sun_extra_inertia=sun_extra_inertia,
                                carrier_extra_inertia=carrier_extra_inertia, waveform="constant",
                                transmission_error=False, damping=False, mesh_sensors="none", node_sensors=False)
    mbs.Assemble()
    names, groups = _coordinate_names(mbs, items)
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


def _coordinate_names(mbs, items) -> tuple[list[str], list[str]]:
    """Names ('sun.theta', 'planet1.x', ...) and groups ('central_rotation', 'central_translation',
    'planet') of the ODE2 coordinates, in the system's order."""
    size = mbs.systemData.ODE2Size()
    names = [f"q{i}" for i in range(size)]
    groups = ["other"] * size
    members = [("sun", items.node_sun, "central"), ("carrier", items.node_carrier, "central")]
    members += [(f"planet{i}", nd, "planet") for i, nd in enumerate(items.node_planets)]
    if items.node_ring is not None:
        members.append(("ring", items.node_ring, "central"))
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


def system_matrices(mbs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, (symmetrised) stiffness and constraint Jacobian ∂g/∂q of the ODE2 part, obtained as
    exudyn.solver.ComputeODE2Eigenvalues obtains them (static solver, numerical Jacobian of user functions)."""
    import exudyn as exu
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, _quiet_settings())
    n, n1, nae = solver.GetODE2size(), solver.GetODE1size(), solver.GetAEsize()
    solver.ComputeMassMatrix(mbs)
    mass = np.asarray(solver.GetSystemMassMatrix())[:n, :n]
    solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=-1, scalarFactor_ODE2_t=0, scalarFactor_ODE1=0)
    if nae:
        solver.ComputeJacobianAE(mbs, scalarFactor_ODE2=1.0, scalarFactor_ODE2_t=0.0, scalarFactor_ODE1=0.0,
                                 velocityLevel=False)
    jac = np.asarray(solver.GetSystemJacobian())
    stiffness = jac[:n, :n]
    constraints = jac[n + n1:n + n1 + nae, :n] if nae else np.zeros((0, n))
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
