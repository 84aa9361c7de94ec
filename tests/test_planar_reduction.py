"""The planar run of a stage whose supports are all rigid is built in minimal coordinates (the rotations alone:
mbs_models.planar.planar_model): it says so, it gives the constrained planar model's line table, and its
modes are the constrained model's."""
import dataclasses

import numpy as np
import pytest

from coupling.presets import get_preset
from coupling.protocol import RunProtocol
from coupling.run import run_drivetrain
from mbs_models.gearbox import as_chain, model_of
from mbs_models.modes import stage_modes
from mbs_models.parameters import Bearing, StageSupports, stage_inertia
from mbs_models.planar import planar_model


def models_of(gearbox):
    return [model_of(stage) for stage in as_chain(gearbox).stages]


def test_only_an_all_rigid_layout_is_reduced():
    gearbox = get_preset("daneshi_far_2012").gearbox
    assert planar_model(models_of(gearbox)) == {"model": "torsional", "translation_coordinates": [],
                                                "reason": planar_model(models_of(gearbox))["reason"]}
    unreduced = planar_model(models_of(gearbox), reduce=False)
    assert unreduced["model"] == "planar"
    assert unreduced["translation_coordinates"] == ["sun", "carrier", "planet0", "planet1", "planet2"]
    # a floating sun on a rigid carrier: partly rigid, kept whole (its rigid supports stay constraints)
    floating = dataclasses.replace(gearbox, supports=StageSupports(sun=Bearing(1e8, 100.0)))
    assert planar_model(models_of(floating))["model"] == "planar"
    # an elastically held ring that turns is a body of its own
    ring = dataclasses.replace(gearbox, supports=StageSupports(ring=Bearing(1e9, 0.0), ring_torsional_stiffness=1e6))
    assert planar_model(models_of(ring))["translation_coordinates"][-1] == "ring"


# the short form by default; the full one (0.2 s + 1 s: every line, f_sg and f_p too, within 0.01 dB) is slow
FORMS = {"short": dict(settle_time=0.05, record_time=0.2, resolution=5.0),
         "full": dict(settle_time=0.2, record_time=1.0, resolution=1.0)}


@pytest.fixture(scope="module", params=["short", pytest.param("full", marks=pytest.mark.slow)])
def paper_runs(request):
    """The paper's preset (all supports rigid) at full load, fast profile: planar (reduced) and planar
    unreduced (rigid supports as constraints). 'full' is 0.2 s + 1 s; 'short' 0.05 s + 0.2 s, whose record still
    holds the constrained model's start transient at the low lines (f_sg 0.39, f_p 0.57 dB apart, measured) while the mesh
    lines agree within 3e-4 dB and T_em's series within 1.4e-6 of its peak."""
    params = get_preset("daneshi_far_2012")
    protocol = RunProtocol(solver_profile="fast", **FORMS[request.param])
    runs = (run_drivetrain(params, protocol, fidelity="planar"),
            run_drivetrain(params, protocol, fidelity="planar", reduce_rigid_supports=False))
    return (*runs, request.param)


def _low_line(line) -> bool:
    """A line below 100 Hz (the rotations' lines and their sidebands near f_s), which a short record gives
    together with the start's transient."""
    return line.predicted_hz < 100.0 if line.signal == "torque" else abs(line.predicted_hz - 50.0) < 100.0


def test_the_reduced_planar_run_says_what_it_did(paper_runs):
    from coupling.run import run_summary
    reduced, unreduced, _ = paper_runs
    summary = run_summary(reduced)  # gearsig run --json
    assert summary["fidelity"] == "planar" and summary["planar_model"] == reduced.metadata["planar_model"]
    assert summary["reaction_force_N"] == reduced.metadata["reaction_force_N"]
    from coupling.commands.run import line_table_text
    assert "the run carried the rotations alone" in line_table_text(reduced, 26.0, 50.0)
    assert "rotations alone" not in line_table_text(unreduced, 26.0, 50.0)
    assert reduced.metadata["fidelity"] == unreduced.metadata["fidelity"] == "planar"
    assert reduced.metadata["planar_model"]["model"] == "torsional"
    assert reduced.metadata["planar_model"]["translation_coordinates"] == []
    assert unreduced.metadata["planar_model"]["model"] == "planar"
    assert len(unreduced.metadata["planar_model"]["translation_coordinates"]) == 5


def test_the_reduced_run_gives_the_constrained_model_line_table(paper_runs):
    """Within 0.01 dB, line by line (measured: 0.005 dB at most, on the torque lines near -160 dB re 26 N m),
    the same mean mesh forces within 1e-4 of their value (measured: the constrained model's lie 3e-5 above
    the reduced one's) and the same mesh-force history
    within 1e-3 of its peak (measured 4e-4)."""
    reduced, unreduced, form = paper_runs
    assert len(reduced.lines) == len(unreduced.lines) >= 11
    for a, b in zip(reduced.lines, unreduced.lines):
        assert (a.signal, a.name) == (b.signal, b.name)
        within = 1.0 if form == "short" and _low_line(a) else 0.01  # short: f_sg 0.39, f_p 0.57 dB measured
        assert a.level_db == pytest.approx(b.level_db, abs=within), (a.signal, a.name, a.level_db, b.level_db)
    for key, force in unreduced.metadata["mean_mesh_force_N"].items():
        assert reduced.metadata["mean_mesh_force_N"][key] == pytest.approx(force, rel=1e-4)
    # the same series (all rigid: no bearing series; both report the supports' reactions)
    assert set(unreduced.series) == set(reduced.series)
    np.testing.assert_allclose(reduced.series["F_reaction_planet0_x"], unreduced.series["F_reaction_planet0_x"],
                               rtol=0.0, atol=1e-3 * np.abs(unreduced.series["F_reaction_planet0_x"]).max())
    np.testing.assert_allclose(reduced.series["F_sp0"], unreduced.series["F_sp0"], rtol=0.0,
                               atol=1e-3 * np.abs(unreduced.series["F_sp0"]).max())


def test_the_reduced_run_reports_the_rigid_pins_reactions(paper_runs):
    """F_reaction_planet<i>_x, _y (the force a planet puts on its pin): their tangential part balances the
    carrier torque on average, N a F_t = −T_c (the pins hold the carrier back), and their radial part holds
    the meshes' radial push and the centripetal force m_p a ω_c²."""
    reduced, _, _ = paper_runs
    s, gb = reduced.series, get_preset("daneshi_far_2012").gearbox
    n, a = gb.number_of_planets, gb.centre_distance
    t_c = reduced.metadata["start"]["carrier_torque_Nm"]
    theta_c = s["theta_carrier"]
    for i, psi in enumerate(gb.planet_angles):
        fx, fy = s[f"F_reaction_planet{i}_x"], s[f"F_reaction_planet{i}_y"]
        tangential = -fx * np.sin(theta_c + psi) + fy * np.cos(theta_c + psi)
        assert np.mean(tangential) == pytest.approx(-t_c / (n * a), rel=0.01)
        assert f"planet{i}_x" in reduced.metadata["reaction_force_N"]
    assert reduced.metadata["series_units"]["F_reaction_planet0_x"] == "N"


def test_the_modes_are_the_reduced_model_and_the_constrained_one():
    """The constrained planar stage's modes (Exudyn's mass and stiffness projected on its constraints) equal
    an eigenproblem of the rotations assembled by hand: J_c + N m_p a² on the carrier (the planets'
    translation on their rigid pins), the mesh stiffness on the base-radius gradients."""
    gearbox = get_preset("daneshi_far_2012").gearbox
    planar = stage_modes(gearbox, fidelity="planar", sun_extra_inertia=0.43)
    inertia = stage_inertia(gearbox, 0.43)
    n, a = gearbox.number_of_planets, gearbox.centre_distance
    masses = [inertia.inertia_sun, inertia.inertia_carrier + n * inertia.mass_planet * a ** 2] + \
        [inertia.inertia_planet] * n
    rbs, rbp, rbr = gearbox.sun.base_radius, gearbox.planet.base_radius, gearbox.ring.base_radius
    stiffness = np.zeros((2 + n, 2 + n))
    for i in range(n):  # δ_sp = rb_s (θ_c − θ_s) − rb_p (θ_p − θ_c), δ_rp = rb_r θ_c + rb_p (θ_p − θ_c)
        g_sp, g_rp = np.zeros(2 + n), np.zeros(2 + n)
        g_sp[[0, 1, 2 + i]] = -rbs, rbs + rbp, -rbp
        g_rp[[1, 2 + i]] = rbr - rbp, rbp
        stiffness += inertia.mean_stiffness_sp * np.outer(g_sp, g_sp) + inertia.mean_stiffness_rp * np.outer(g_rp, g_rp)
    m_half = np.diag(1.0 / np.sqrt(masses))
    omega2 = np.linalg.eigvalsh(m_half @ stiffness @ m_half)
    by_hand = np.sqrt(np.clip(omega2[1:], 0.0, None)) / (2.0 * np.pi)
    flexible = [f for f in planar.natural_frequencies_hz if f > 0.0]
    np.testing.assert_allclose(flexible, by_hand, rtol=1e-6)
    torsional = stage_modes(gearbox, fidelity="torsional", sun_extra_inertia=0.43)
    np.testing.assert_allclose(flexible, [f for f in torsional.natural_frequencies_hz if f > 0.0], rtol=1e-6)
