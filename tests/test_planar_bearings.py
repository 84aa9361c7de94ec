"""The planar stage's elastic bearings: their forces and deflections from the node coordinates
(mbs_models.planar.bearing_series) against Exudyn's own spring-damper connectors and against the members'
force balance."""
import math
from pathlib import Path

import exudyn as exu
import numpy as np
import pytest
from exudyn.itemInterface import LoadCoordinate, SensorObject

from coupling.config import load_config
from mbs_models.planar import bearing_series
from mbs_models.stage import add_planetary_stage, default_simulation_settings
PLANAR_BEARINGS = Path(__file__).resolve().parent.parent / "examples" / "planar_bearings.toml"

WC = 2 * math.pi * 512 / 60
TC = 79.5
STEP = 2.5e-5


def run_stage(kernels=None, steps=400, connector_sensors=False):
    """examples/planar_bearings.toml's stage (four planets, elastic bearings everywhere, the ring a body on
    a torsional spring) at rated carrier torque; returns (mbs, items, {member: [force sensor per connector]})."""
    gearbox = load_config(PLANAR_BEARINGS).gearbox
    mbs = exu.SystemContainer().AddSystem()
    items = add_planetary_stage(mbs, gearbox, fidelity="planar", sun_extra_inertia=0.43, initial_carrier_speed=WC,
                                preload_carrier_torque=TC, mesh_sensors="none", kernels=kernels)
    rs, rr = gearbox.sun.base_radius, gearbox.ring.base_radius
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_carrier, load=TC))
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_sun, load=-TC * rs / (rs + rr)))
    sensors = {}
    if connector_sensors:
        sensors = {member: [mbs.AddSensor(SensorObject(objectNumber=c, outputVariableType=exu.OutputVariableType.Force,
                                                       storeInternal=True, writeToFile=False)) for c in connectors]
                   for member, connectors in items.extra["bearing_connectors"].items()}
    mbs.Assemble()
    mbs.SolveDynamic(default_simulation_settings(STEP, steps * STEP))
    assert mbs.sys["dynamicSolver"].it.currentStepIndex - 1 == steps
    return mbs, items, sensors


def test_bearing_forces_from_the_coordinates_are_the_connectors_forces():
    """F = k d + c ḋ from the node coordinates equals what each Exudyn spring-damper reports (the coordinate
    connectors of sun, carrier and ring on x and y; the Cartesian connector from a pin point to its planet)."""
    mbs, items, sensors = run_stage(connector_sensors=True)
    _, q, v = items.node_states(mbs)
    series = bearing_series(items.gearbox, q, v)
    assert sorted(sensors) == ["carrier", "planet0", "planet1", "planet2", "planet3", "ring", "sun"]
    for member, found in sensors.items():
        stored = [np.asarray(mbs.GetSensorStoredData(s)) for s in found]
        fx, fy = (stored[0][:, 1], stored[1][:, 1]) if len(stored) == 2 else (stored[0][:, 1], stored[0][:, 2])
        for axis, exudyn_force in (("x", fx), ("y", fy)):
            ours = series[f"F_bearing_{member}_{axis}"]
            scale = np.abs(exudyn_force).max()
            assert scale > 0.0, (member, axis)
            np.testing.assert_allclose(ours, exudyn_force, rtol=0, atol=1e-9 * scale + 1e-12, err_msg=member + axis)
    pin = np.hypot(series["F_bearing_planet0_x"], series["F_bearing_planet0_y"])
    assert pin.mean() > 100.0  # the pins carry the carrier torque (T_c / (N a) = 500 N): a real load


def test_a_rigid_bearing_has_no_series():
    gearbox = load_config(PLANAR_BEARINGS).gearbox
    import dataclasses

    from mbs_models.parameters import Bearing
    supports = dataclasses.replace(gearbox.supports, sun=Bearing(), planet=Bearing())
    rigid = dataclasses.replace(gearbox, supports=supports)
    q = np.zeros((3, 3 * (3 + gearbox.number_of_planets)))
    names = bearing_series(rigid, q, q)
    assert sorted({name.split("_")[2] for name in names}) == ["carrier", "ring"]


def test_bearings_in_the_kernel_move_the_stage_as_the_connectors_do():
    """Generated kernels carry the elastic bearings (no spring-damper connectors left, the analytic Jacobian
    includes them): the same motion as the readable path, whose bearings are Exudyn's connectors, within
    Newton's tolerance, and the same bearing forces within 1e-6 of the largest."""
    mbs_c, items_c, _ = run_stage()
    mbs_k, items_k, _ = run_stage(kernels="python")
    assert items_k.extra["kernels"] is not None and items_k.extra["bearing_connectors"] == {}
    assert sorted(items_k.extra["kernel_bearings"]) == ["carrier", "planet", "ring", "sun"]
    assert len(items_c.extra["bearing_connectors"]) == 7 and items_c.extra["kernel_bearings"] == {}
    _, qc, vc = items_c.node_states(mbs_c)
    _, qk, vk = items_k.node_states(mbs_k)
    translations = [j for j in range(qc.shape[1]) if j % 3 != 2]
    scale = np.abs(qc[:, translations]).max()
    assert scale > 1e-7  # the members do move on their bearings
    np.testing.assert_allclose(qk[:, translations], qc[:, translations], rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(qk[:, 2::3], qc[:, 2::3], rtol=0, atol=1e-9)
    fc, fk = bearing_series(items_c.gearbox, qc, vc), bearing_series(items_k.gearbox, qk, vk)
    peak = max(np.abs(values).max() for name, values in fc.items() if name.startswith("F_"))  # the pins' ~500 N
    for name, values in fc.items():
        if name.startswith("F_"):  # (the central members' forces cancel to ~1e-9 N: equally spaced planets)
            np.testing.assert_allclose(fk[name], values, rtol=0, atol=1e-6 * peak, err_msg=name)


def test_the_kernel_bearing_jacobian_is_the_force_derivative():
    """The planar kernel's J (stiffness part, f_ode2 = 1, f_ode2_t = 0) against −∂Q/∂q by central differences
    at a displaced state, over the bearing terms: the difference of the kernels with and without bearings."""
    from mbs_models import kernels as _kernels
    mbs, items, _ = run_stage(kernels="python", steps=10)
    desc = items.law.description(fidelity="planar")
    desc["ring_body"] = True
    with_b = dict(desc, bearings={m: list(v) for m, v in items.extra["kernel_bearings"].items()})
    kb, k0 = _kernels.compile_kernels(with_b, "python"), _kernels.compile_kernels(desc, "python")
    _, q, v = items.node_states(mbs)
    rng = np.random.default_rng(7)
    q0 = q[-1] + 1e-6 * rng.standard_normal(q.shape[1])
    v0 = v[-1]

    def bearing_force(x):
        return np.array(kb.evaluate_force(0.0, x, v0)) - np.array(k0.evaluate_force(0.0, x, v0))
    size = q0.size
    numeric = np.zeros((size, size))
    for j in range(size):
        h = 1e-9 if j % 3 != 2 else 1e-8
        e = np.zeros(size)
        e[j] = h
        numeric[:, j] = -(bearing_force(q0 + e) - bearing_force(q0 - e)) / (2 * h)
    def stiffness(kern):  # the planar Jacobian's call (mbs_models.kernel_functions.exudyn_pair_functions)
        matrix = np.zeros((size, size))
        kern.jacobian(0.0, *map(float, q0), *map(float, v0), 1.0, 0.0, *kern.force_arguments, matrix)
        return matrix
    analytic = stiffness(kb) - stiffness(k0)
    k_pin = items.gearbox.supports.planet.stiffness
    # exact, the geometric term F ∂²d/∂θ_c² and the damper's c ∂ḋ/∂θ_c included (the differences' rounding:
    # ~1e-6 of k a²)
    np.testing.assert_allclose(analytic, numeric, rtol=0, atol=1e-5 * k_pin * items.gearbox.centre_distance ** 2)
    assert np.abs(analytic).max() >= k_pin


def test_rigid_support_reactions_are_the_joints_reaction_forces():
    """The rigid pins' reactions from the mesh forces' balance and the planet's centripetal and tangential
    inertia (mbs_models.planar.rigid_support_reactions) against the Lagrange multipliers of the constrained
    planar stage's ObjectJointRevolute2D: equal on average to 1e-5 of the peak, and within 1 % of the peak at
    every step (generalized-α's multipliers carry its algorithmic accelerations: measured 0.6 %)."""
    from coupling.presets import get_preset
    from mbs_models.planar import rigid_support_reactions
    gearbox = get_preset("daneshi_far_2012").gearbox
    mbs = exu.SystemContainer().AddSystem()
    items = add_planetary_stage(mbs, gearbox, fidelity="planar", sun_extra_inertia=0.43, initial_carrier_speed=WC,
                                preload_carrier_torque=TC, mesh_sensors="none")
    rs, rr = gearbox.sun.base_radius, gearbox.ring.base_radius
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_carrier, load=TC))
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_sun, load=-TC * rs / (rs + rr)))
    joints = [c for c in items.support_connectors if mbs.GetObject(c)["objectType"] == "JointRevolute2D"]
    assert len(joints) == gearbox.number_of_planets
    sensors = [mbs.AddSensor(SensorObject(objectNumber=c, outputVariableType=exu.OutputVariableType.Force,
                                          storeInternal=True, writeToFile=False)) for c in joints]
    mbs.Assemble()
    mbs.SolveDynamic(default_simulation_settings(STEP, 400 * STEP))
    t, angles, speeds = items.coordinates(mbs)
    history = items.mesh_history(mbs)
    reactions = rigid_support_reactions(gearbox, items.law, t, angles, speeds, history.force_sp, history.force_rp)
    for i, sensor in enumerate(sensors):
        stored = np.asarray(mbs.GetSensorStoredData(sensor))
        for axis, column in (("x", 1), ("y", 2)):
            exudyn_force, ours = stored[5:, column], reactions[f"F_reaction_planet{i}_{axis}"][5:]
            peak = np.abs(exudyn_force).max()
            assert peak > 100.0
            assert abs(np.mean(ours - exudyn_force)) < 1e-5 * peak, (i, axis)
            np.testing.assert_allclose(ours, exudyn_force, rtol=0, atol=0.01 * peak)
    # equally spaced planets: the central members' reactions cancel
    for member in ("sun", "carrier", "ring"):
        assert np.abs(reactions[f"F_reaction_{member}_x"]).max() < 1e-6 * peak


def test_the_drive_train_line_table_is_the_one_with_bearing_connectors(monkeypatch):
    """examples/planar_bearings.toml at full load (fast profile, 0.05 s + 0.2 s): the run with its bearings in
    the mesh kernel and their series from the coordinates against the same run with the bearings as Exudyn
    spring-dampers (as planar runs were built before): line tables within 0.01 dB (measured 2e-4 dB; 7e-5 dB
    over 0.2 s + 1 s), pin forces within 1e-5 of their peak (measured 1e-7); the metadata says where the
    bearings were."""
    import mbs_models.stage as stage_module
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    params = load_config(PLANAR_BEARINGS)
    # the given 4e-5 s step (the step rule takes 8e-6 s for this file: five times the steps, the same question)
    protocol = RunProtocol(settle_time=0.05, record_time=0.2, resolution=5.0, solver_profile="fast", step_rule="fixed")
    kernel = run_drivetrain(params, protocol)
    monkeypatch.setattr(stage_module, "planar_kernels_available", lambda *args: False)
    connectors = run_drivetrain(params, protocol)
    members = ["sun", "carrier", "planet0", "planet1", "planet2", "planet3", "ring"]
    assert kernel.metadata["planar_model"]["elastic_bearings"] == {"mesh_kernel": members, "connectors": []}
    assert connectors.metadata["planar_model"]["elastic_bearings"] == {"mesh_kernel": [], "connectors": members}
    assert len(kernel.lines) == len(connectors.lines) >= 11
    for a, b in zip(connectors.lines, kernel.lines):
        assert (a.signal, a.name) == (b.signal, b.name)
        assert b.level_db == pytest.approx(a.level_db, abs=0.01), (a.signal, a.name, a.level_db, b.level_db)
    peak = np.abs(connectors.series["F_bearing_planet0_x"]).max()
    assert peak > 100.0
    for name, values in connectors.series.items():
        if name.startswith("F_bearing_"):
            np.testing.assert_allclose(kernel.series[name], values, rtol=0, atol=1e-5 * peak, err_msg=name)
