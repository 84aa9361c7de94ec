"""A planar stage whose carrier and planet pins are rigid and whose sun (or ring) floats on an elastic bearing,
in minimal coordinates (mbs_models.planar_minimal): the carrier and the planets carry their rotations alone.
Its kernel is the full planar kernel contracted along the pin motion, and its run is the full model's."""
import dataclasses
import math

import numpy as np
import pytest

from coupling.presets import get_preset
from coupling.protocol import RunProtocol
from coupling.run import run_drivetrain
from mbs_models import kernels as _kernels
from mbs_models.fault_kinds import PlanetPositionError
from mbs_models.kinematics import resolve_mesh_law
from mbs_models.parameters import Bearing, StageSupports
from mbs_models.planar_minimal import expand_states, minimal_layout


def floating(sun=Bearing(1e8, 500.0), ring=None):
    gearbox = get_preset("daneshi_far_2012").gearbox
    supports = StageSupports(sun=sun or Bearing()) if ring is None else StageSupports(
        sun=sun or Bearing(), ring=ring, ring_torsional_stiffness=1e6, ring_torsional_damping=10.0)
    return dataclasses.replace(gearbox, supports=supports)


def test_which_layouts_are_minimal():
    assert minimal_layout(floating()) == {"sun": True, "ring": None}
    assert minimal_layout(floating(sun=None, ring=Bearing(1e9, 0.0))) == {"sun": False, "ring": True}
    assert minimal_layout(get_preset("daneshi_far_2012").gearbox) is None  # all rigid: the torsional model
    elastic_pins = dataclasses.replace(floating(), supports=StageSupports(sun=Bearing(1e8), planet=Bearing(1e8)))
    assert minimal_layout(elastic_pins) is None  # the planets translate on their pins: the full model


@pytest.mark.parametrize("gearbox", [floating(), floating(ring=Bearing(1e9, 1000.0))], ids=["sun", "sun and ring"])
def test_the_minimal_kernel_is_the_full_kernel_along_the_pin_motion(gearbox):
    """At a random state: the minimal kernel's forces equal the full planar kernel's at the expanded state
    (carrier centred, planets on their pin points) contracted with ∂q_full/∂q_min (the planets' x, y turn
    with θ_c), and its Jacobian's stiffness part equals −∂Q/∂q by central differences."""
    layout = minimal_layout(gearbox)
    law = resolve_mesh_law(gearbox, 0.43, waveform="constant")  # dk/dφ = 0: the term J leaves out
    desc = law.description(fidelity="planar")
    desc["ring_body"] = layout["ring"] is not None
    bearings = {m: [getattr(gearbox.supports, m).stiffness, getattr(gearbox.supports, m).damping]
                for m in ("sun", "ring") if layout.get(m)}
    minimal = _kernels.compile_kernels(dict(desc, layout=layout, bearings=bearings), "python")
    full = _kernels.compile_kernels(dict(desc, bearings=bearings), "python")
    n, a = gearbox.number_of_planets, gearbox.centre_distance
    rng = np.random.default_rng(11)
    size = minimal.size
    q = 1e-5 * rng.standard_normal(size)
    v = 1e-2 * rng.standard_normal(size)
    sun_th = 2 if layout["sun"] else 0
    q[sun_th + 1] += 0.3  # the carrier turned on: the lines of action turn with it
    v[sun_th + 1] += 50.0
    qf, vf = expand_states(gearbox, layout, q[None, :], v[None, :])
    qf, vf = qf[0], vf[0]
    q_full = np.array(full.evaluate_force(0.0, qf, vf))
    # contraction: the minimal coordinates' virtual work, planet i's (x, y) = a (cos, sin)(θ_c + ψ_i) − const
    contracted = []
    j_full = 0
    thc = qf[5]
    members = ["sun", "carrier"] + [f"planet{i}" for i in range(n)] + (["ring"] if layout["ring"] is not None else [])
    translating = {"sun": layout["sun"], "ring": layout["ring"]}
    for member in members:
        block = q_full[j_full:j_full + 3]
        if translating.get(member):
            contracted += list(block)
        elif member == "carrier":
            pins = sum(q_full[6 + 3 * i] * (-a * math.sin(thc + psi)) + q_full[7 + 3 * i] * (a * math.cos(thc + psi))
                       for i, psi in enumerate(gearbox.planet_angles))
            contracted.append(block[2] + pins)
        else:
            contracted.append(block[2])
        j_full += 3
    np.testing.assert_allclose(minimal.evaluate_force(0.0, q, v), contracted, rtol=1e-9,
                               atol=1e-9 * np.abs(contracted).max())

    # the Jacobian at rest on the turned carrier: J leaves out, as the full planar one, dk/dφ δ (zero with this
    # waveform), F ∂g/∂q (F ~ k δ, here 1e-7 of k a) and the dampers' c ∂(g·v)/∂q (v = 0 here)
    q0, v0 = 1e-9 * rng.standard_normal(size), np.zeros(size)
    q0[sun_th + 1] += 0.3
    matrix = np.zeros((size, size))
    minimal.jacobian(0.0, *map(float, q0), *map(float, v0), 1.0, 0.0, *minimal.force_arguments, matrix)
    numeric = np.zeros((size, size))
    for j in range(size):
        e = np.zeros(size)
        e[j] = 1e-9
        numeric[:, j] = -(np.array(minimal.evaluate_force(0.0, q0 + e, v0))
                          - np.array(minimal.evaluate_force(0.0, q0 - e, v0))) / 2e-9
    scale = np.abs(matrix).max()
    np.testing.assert_allclose(matrix, numeric, rtol=0, atol=1e-6 * scale)
    assert scale > 1e7


# the short form by default; the full one (0.2 s + 1 s: every line 20 dB above its floor within 0.01 dB) is slow
FORMS = {"short": dict(settle_time=0.05, record_time=0.2, resolution=5.0),
         "full": dict(settle_time=0.2, record_time=1.0, resolution=1.0)}


@pytest.fixture(scope="module", params=["short", pytest.param("full", marks=pytest.mark.slow)])
def floating_sun_runs(request):
    """The paper's stage with its sun on a 1e8 N/m bearing and planet 0's pin 0.05 µm ahead (half its static
    mesh deflection: the sun floats to even the shares out), full load, fast profile, at 4e-5 s: minimal and
    full; 'full' 0.2 s + 1 s, 'short' 0.05 s + 0.2 s (whose record holds the start's transient at the lines
    below 100 Hz)."""
    params = dataclasses.replace(get_preset("daneshi_far_2012"), gearbox=floating(), fidelity="planar",
                                 faults=(PlanetPositionError(0, 5e-8),))
    protocol = RunProtocol(solver_profile="fast", step_rule="fixed", **FORMS[request.param])
    return (run_drivetrain(params, protocol), run_drivetrain(params, protocol, reduce_rigid_supports=False),
            request.param)


def test_the_floating_sun_run_in_minimal_coordinates_is_the_full_models(floating_sun_runs):
    """Every line 20 dB or more above its floor within 0.01 dB (measured 0.006 dB), those nearer the floor
    within 1 dB (the torque's f_c, 10 dB above a floor at -178 dB re 26 N m: 0.43 dB); the sun's bearing
    force within 1e-3 of its peak (about 6 N, the force that evens out the planets' shares) and the same
    load-sharing factor; the metadata says that only the sun translates."""
    minimal, full, form = floating_sun_runs
    assert minimal.metadata["planar_model"]["translation_coordinates"] == ["sun"]
    assert minimal.metadata["planar_model"]["elastic_bearings"]["mesh_kernel"] == ["sun"]
    assert len(full.metadata["planar_model"]["translation_coordinates"]) == 5
    assert len(minimal.lines) == len(full.lines) >= 11
    for a, b in zip(full.lines, minimal.lines):
        assert (a.signal, a.name) == (b.signal, b.name)
        near_floor = min(a.above_floor_db, b.above_floor_db) < 20.0
        low = a.predicted_hz < 100.0 if a.signal == "torque" else abs(a.predicted_hz - 50.0) < 100.0
        loose = near_floor or (form == "short" and low)  # the short record's start transient
        assert b.level_db == pytest.approx(a.level_db, abs=1.0 if loose else 0.01), (a.signal, a.name)
    for axis in "xy":
        force = full.series[f"F_bearing_sun_{axis}"]
        peak = np.abs(force).max()
        np.testing.assert_allclose(minimal.series[f"F_bearing_sun_{axis}"], force, rtol=0, atol=1e-3 * peak)
    assert np.hypot(full.series["F_bearing_sun_x"], full.series["F_bearing_sun_y"]).mean() > 1.0
    assert minimal.metadata["load_sharing_factor"] == pytest.approx(full.metadata["load_sharing_factor"], abs=1e-5)
    assert 1.005 < full.metadata["load_sharing_factor"] < 1.05  # the error still shows, evened out by the sun
