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
