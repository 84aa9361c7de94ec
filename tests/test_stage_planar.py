"""Planar fidelity (mbs_models.planar): reduction to the torsional model, bearings, load sharing, modes."""
import dataclasses
import math

import exudyn as exu
import numpy as np
import pytest
from exudyn.itemInterface import LoadCoordinate, ObjectConnectorCoordinate

from coupling.presets import get_preset
from mbs_models.modes import stage_modes
from mbs_models.parameters import Bearing, StageSupports
from mbs_models.stage import add_planetary_stage, default_simulation_settings

WC = 2 * math.pi * 512 / 60
TC = 79.5


@pytest.fixture(scope="module")
def paper():
    return get_preset("daneshi_far_2012").gearbox


def _run(gearbox, fidelity, end_time=0.02, step=2.5e-5):
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    items = add_planetary_stage(mbs, gearbox, fidelity=fidelity, sun_extra_inertia=0.43, initial_carrier_speed=WC,
                                preload_carrier_torque=TC, mesh_sensors="per_mesh")
    rs, rr = gearbox.sun.base_radius, gearbox.ring.base_radius
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_carrier, load=TC))
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_sun, load=-TC * rs / (rs + rr)))
    mbs.Assemble()
    mbs.SolveDynamic(default_simulation_settings(step, end_time))
    assert mbs.sys["dynamicSolver"].it.currentStepIndex - 1 == round(end_time / step)
    t, q, w = items.coordinates(mbs)
    forces = np.column_stack([mbs.GetSensorStoredData(s)[:, 2] for s in items.sensors_sp + items.sensors_rp])
    return sc, mbs, items, q, w, forces


def test_planar_with_rigid_bearings_gives_the_torsional_motion(paper):
    gb = dataclasses.replace(paper, mesh=dataclasses.replace(paper.mesh, phasing="geometric"))
    *_, qt, wt, ft = _run(gb, "torsional")
    *_, qp, wp, fp = _run(gb, "planar")
    np.testing.assert_allclose(qp, qt, rtol=0, atol=1e-8)
    np.testing.assert_allclose(wp, wt, rtol=0, atol=1e-4)  # rad/s, against ~160 rad/s
    np.testing.assert_allclose(fp, ft, rtol=1e-4)
    assert np.ptp(ft) > 10.0  # a varying load, not a trivial agreement


def test_elastic_bearings_change_the_motion(paper):
    soft = StageSupports(sun=Bearing(5e6, 50.0), carrier=Bearing(5e7, 50.0), planet=Bearing(5e7, 50.0))
    gb = dataclasses.replace(paper, supports=soft,
                             mesh=dataclasses.replace(paper.mesh, phasing="geometric"))
    _, mbs, items, q, w, f = _run(gb, "planar")
    sun_xy = mbs.GetSensorStoredData(items.sensor_angles[0])[:, 1:3]
    assert np.max(np.abs(sun_xy)) > 1e-8  # the sun floats on its bearing
    assert np.all(np.isfinite(f))


def test_static_load_sharing_on_bearings(paper):
    """Equal spacing, in-phase meshes, floating sun and elastic pins: every planet still carries
    T_c / (N (rb_s + rb_r)), and the sun stays centred."""
    soft = StageSupports(sun=Bearing(2e6), planet=Bearing(1e8), ring=Bearing(1e8), ring_torsional_stiffness=1e9)
    gb = dataclasses.replace(paper, supports=soft)
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    items = add_planetary_stage(mbs, gb, fidelity="planar", sun_extra_inertia=0.43, waveform="constant",
                                transmission_error=False, mesh_sensors="grouped")
    mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[items.marker_ground, items.marker_sun]))
    mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_carrier, load=TC))
    mbs.Assemble()
    ss = default_simulation_settings(1.0, 1.0)
    ss.staticSolver.newton.absoluteTolerance = 1e-8
    mbs.SolveStatic(ss)
    n = gb.number_of_planets
    values = np.array(mbs.GetSensorValues(items.sensor_meshes))
    share = TC / (n * (gb.sun.base_radius + gb.ring.base_radius))
    np.testing.assert_allclose(values[2 * n:], share, rtol=1e-5)
    sun = np.ravel(mbs.GetNodeOutput(items.node_sun, exu.OutputVariableType.Coordinates))
    assert np.hypot(sun[0], sun[1]) < 1e-9


def test_planar_modes(paper):
    rigid = stage_modes(paper, fidelity="planar", sun_extra_inertia=0.43)
    torsional = stage_modes(paper, fidelity="torsional", sun_extra_inertia=0.43)
    np.testing.assert_allclose(rigid.natural_frequencies_hz, torsional.natural_frequencies_hz, rtol=1e-6)
    soft = StageSupports(sun=Bearing(1e8), carrier=Bearing(1e8), planet=Bearing(1e8), ring=Bearing(1e8),
                         ring_torsional_stiffness=1e8)
    modes = stage_modes(dataclasses.replace(paper, supports=soft), fidelity="planar", sun_extra_inertia=0.43)
    f = np.array(modes.natural_frequencies_hz)
    # Lin and Parker 1999, N = 3 equally spaced planets: rotational modes single, translational modes in
    # pairs, N − 3 = 0 planet modes; 3 (2 + N + 1) coordinates minus one rigid-body rotation
    assert len(f) == 18 and modes.mode_types.count("rigid") == 0 or modes.mode_types.count("rigid") == 1
    assert "planet" not in modes.mode_types and "mixed" not in modes.mode_types
    trans = f[[t == "translational" for t in modes.mode_types]]
    assert len(trans) % 2 == 0
    np.testing.assert_allclose(trans[0::2], trans[1::2], rtol=1e-6)


def test_planar_post_processing_matches_sensors(paper):
    soft = StageSupports(sun=Bearing(5e6, 50.0), planet=Bearing(5e7, 50.0), ring=Bearing(1e8, 100.0),
                         ring_torsional_stiffness=1e7)
    gb = dataclasses.replace(paper, supports=soft,
                             transmission_error=dataclasses.replace(paper.transmission_error, form="kinematic"))
    _, mbs, items, q, w, forces = _run(gb, "planar", end_time=0.01)
    hist = items.mesh_history(mbs)
    np.testing.assert_allclose(np.hstack([hist.force_sp, hist.force_rp]), forces, rtol=1e-6, atol=1e-6)
