"""Shaft element (mbs_models.shaft) and a stage driving a generator inertia through it."""
import math

import exudyn as exu
import numpy as np
import pytest
from exudyn.itemInterface import MarkerNodeCoordinate, Node1D, ObjectRotationalMass1D
from scipy.linalg import eigh

from coupling.presets import get_preset
from mbs_models.modes import system_matrices
from mbs_models.parameters import Shaft
from mbs_models.shaft import add_shaft
from mbs_models.stage import add_planetary_stage
from mbs_models.validation import ParameterError


def _two_inertias(j1, j2, shaft):
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    markers = []
    for j in (j1, j2):
        n = mbs.AddNode(Node1D())
        mbs.AddObject(ObjectRotationalMass1D(inertia=j, nodeNumber=n))
        markers.append(mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=n, coordinate=0)))
    add_shaft(mbs, markers[0], markers[1], shaft)
    mbs.Assemble()
    m, k, _ = system_matrices(mbs)
    return sc, np.sqrt(np.abs(eigh(k, m, eigvals_only=True))) / (2 * math.pi)


def test_shaft_inertia_split_to_ends():
    k, js = 1e4, 0.3
    _, f = _two_inertias(1.0, 2.0, Shaft(torsional_stiffness=k, inertia=js))
    j1, j2 = 1.0 + js / 2, 2.0 + js / 2
    assert f[0] < 1e-3
    assert f[1] == pytest.approx(math.sqrt(k * (1 / j1 + 1 / j2)) / (2 * math.pi), rel=1e-6)


def test_shaft_as_a_body():
    k, js = 1e4, 0.3
    _, f = _two_inertias(1.0, 2.0, Shaft(torsional_stiffness=k, inertia=js, inertia_model="body"))
    m = np.diag([1.0, js, 2.0])
    kk = 2 * k * np.array([[1, -1, 0], [-1, 2, -1], [0, -1, 1]])
    expected = np.sqrt(np.abs(eigh(kk, m, eigvals_only=True))) / (2 * math.pi)
    np.testing.assert_allclose(f[1:], expected[1:], rtol=1e-6)


def test_stage_with_shaft_to_generator():
    gb = get_preset("daneshi_far_2012").gearbox
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    items = add_planetary_stage(mbs, gb, waveform="constant", transmission_error=False, mesh_sensors="none")
    gen = mbs.AddNode(Node1D())
    mbs.AddObject(ObjectRotationalMass1D(inertia=0.43, nodeNumber=gen))
    marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=gen, coordinate=0))
    add_shaft(mbs, items.marker_sun, marker, Shaft(torsional_stiffness=2e4))
    mbs.Assemble()
    m, k, _ = system_matrices(mbs)
    f = np.sqrt(np.abs(eigh(k, m, eigvals_only=True))) / (2 * math.pi)
    # a soft shaft adds a low mode: generator against the gearbox reduced to the sun
    ratio = 1 + gb.ring.base_radius / gb.sun.base_radius
    planet = (1 - gb.ring.base_radius / gb.planet.base_radius) / ratio
    inertia = items.inertia_sun + items.inertia_carrier / ratio ** 2 + 3 * items.inertia_planet * planet ** 2
    expected = math.sqrt(2e4 * (1 / 0.43 + 1 / inertia)) / (2 * math.pi)
    # rigid gears in the closed form; the meshes' compliance (modes near 10 kHz) lowers it by ~(f/10 kHz)^2
    assert f[1] == pytest.approx(expected, rel=5e-3)
    assert f[1] < expected


def test_shaft_needs_coordinate_markers():
    gb = get_preset("daneshi_far_2012").gearbox
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    items = add_planetary_stage(mbs, gb, fidelity="planar", mesh_sensors="none")
    with pytest.raises(ParameterError, match="MarkerNodeCoordinate"):
        add_shaft(mbs, items.rigid_marker_sun, items.marker_carrier, Shaft(torsional_stiffness=1e3))
    with pytest.raises(ParameterError, match="inertia"):
        Shaft(torsional_stiffness=1e3, inertia=0.0, inertia_model="body")
