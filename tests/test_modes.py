"""Modal analysis of a stage about rest (mbs_models.modes) against hand-derived closed forms; `gearsig modes`."""
import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from coupling.presets import get_preset
from mbs_models.modes import stage_modes
from mbs_models.parameters import stage_inertia
from mbs_models.kinematics import resolve_mesh_law


@pytest.fixture(scope="module")
def one_planet():
    return dataclasses.replace(get_preset("daneshi_far_2012").gearbox, planet_angles=(0.0,))


def test_one_planet_carrier_held_closed_form(one_planet):
    """Carrier held, one planet: sun (θ_s) and planet (θ_p) with δ_sp = −rb_s θ_s − rb_p θ_p, δ_rp = rb_p θ_p.
    det(K − λM) = 0 gives J_s J_p λ² − (J_s (k_sp + k_rp) rb_p² + J_p k_sp rb_s²) λ + k_sp k_rp rb_s² rb_p² = 0."""
    gb = one_planet
    law = resolve_mesh_law(gb, 0.43)
    inertia = stage_inertia(gb, 0.43)
    js, jp = inertia.inertia_sun, inertia.inertia_planet
    rs, rp = gb.sun.base_radius, gb.planet.base_radius
    ksp, krp = law.mean_stiffness_sp, law.mean_stiffness_rp
    a, b, c = js * jp, js * (ksp + krp) * rp ** 2 + jp * ksp * rs ** 2, ksp * krp * rs ** 2 * rp ** 2
    lam = np.sort([(b - math.sqrt(b * b - 4 * a * c)) / (2 * a), (b + math.sqrt(b * b - 4 * a * c)) / (2 * a)])
    expected = np.sqrt(lam) / (2 * math.pi)
    modes = stage_modes(gb, sun_extra_inertia=0.43, fixed=("carrier",))
    np.testing.assert_allclose(modes.natural_frequencies_hz, expected, rtol=1e-6)
    assert "carrier.theta" not in modes.coordinate_names


def test_free_stage_has_one_rigid_mode_along_the_kinematics(one_planet):
    gb = one_planet
    modes = stage_modes(gb, sun_extra_inertia=0.43)
    assert modes.natural_frequencies_hz[0] == 0.0 and all(f > 1000 for f in modes.natural_frequencies_hz[1:])
    assert modes.mode_types[0] == "rigid"
    shape = modes.mode_shapes[:, 0] / modes.mode_shapes[1, 0]  # carrier = 1
    rs, rp, rr = gb.sun.base_radius, gb.planet.base_radius, gb.ring.base_radius
    np.testing.assert_allclose(shape, [1 + rr / rs, 1.0, 1 - rr / rp], rtol=1e-5)


def test_paper_stage_modes():
    modes = stage_modes(get_preset("daneshi_far_2012").gearbox, sun_extra_inertia=0.43)
    f = np.array(modes.natural_frequencies_hz)
    assert np.all(np.diff(f) >= 0)
    assert f[0] == 0.0
    # SPEC.md section 3: a sun-carrier mode near 10 kHz, planet modes near 45-55 kHz
    assert 8e3 < f[1] < 12e3 and modes.mode_types[1] == "rotational"
    # equally spaced identical planets: an (N−1)-fold planet mode in which sun and carrier stand still
    assert modes.mode_types.count("planet") == 2
    planet = [fi for fi, t in zip(f, modes.mode_types) if t == "planet"]
    assert planet[0] == pytest.approx(planet[1], rel=1e-9) and 4e4 < planet[0] < 5.5e4


def test_cli_json():
    out = subprocess.run([sys.executable, "-m", "coupling.cli", "modes", "--json"], capture_output=True, text=True,
                         check=True)
    data = json.loads(out.stdout)
    assert data["natural_frequencies_hz"][0] == 0.0
    assert len(data["mode_types"]) == len(data["natural_frequencies_hz"]) == 5
    bad = subprocess.run([sys.executable, "-m", "coupling.cli", "modes", "--fidelity", "spatial"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "torsional" in bad.stderr and "planar" in bad.stderr
