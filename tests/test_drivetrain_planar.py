"""The planar drive train: it runs, from the API, the CLI and a TOML file; with stiff
bearings it is the torsional model; its power balances; its bearing forces are in the result."""
import contextlib
import dataclasses
import io
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_PLANAR_RUN

from coupling.cli import main
from coupling.config import load_config
from coupling.presets import get_preset
from coupling.protocol import RunProtocol
from coupling.results import RunResult
from coupling.run import run_drivetrain
from electrical.grid import phase_voltages
from mbs_models.kinematics import resolve_mesh_law
from mbs_models.parameters import Bearing, StageSupports, stage_inertia
from mbs_models.validation import ParameterError

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PLANAR_BEARINGS = EXAMPLES / "planar_bearings.toml"
SHORT = ["--settle", "0.02", "--record", "0.1", "--resolution", "10"]


def cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def stiff_bearings(params, stiffness=1e12):
    bearing = Bearing(stiffness=stiffness, damping=0.0)
    supports = StageSupports(sun=bearing, carrier=bearing, planet=bearing)
    return dataclasses.replace(params, gearbox=dataclasses.replace(params.gearbox, supports=supports))


def compare_lines(protocol):
    params = stiff_bearings(get_preset("daneshi_far_2012"))
    torsional = run_drivetrain(params, protocol)
    planar = run_drivetrain(params, protocol, fidelity="planar")
    assert torsional.metadata["fidelity"] == "torsional" and planar.metadata["fidelity"] == "planar"
    assert planar.metadata["solver_statistics"]["solver_path"] == "reference"
    pairs = [(a, b) for a, b in zip(torsional.lines, planar.lines)]
    assert len(pairs) == len(torsional.lines) == len(planar.lines) >= 11
    for a, b in pairs:
        assert (a.signal, a.name) == (b.signal, b.name)
        assert b.level_db == pytest.approx(a.level_db, abs=0.5), (a.signal, a.name, a.level_db, b.level_db)
    return torsional, planar


def test_planar_with_stiff_bearings_is_the_torsional_model():
    """1e12 N/m bearings: the planar stage's line table equals the torsional stage's within 0.5 dB
    (short form; the slow form below, 0.2 s + 1 s, measured 0.002 dB)."""
    compare_lines(RunProtocol(settle_time=0.02, record_time=0.1, resolution=10.0))


@pytest.mark.slow
def test_planar_with_stiff_bearings_is_the_torsional_model_1s_record():
    compare_lines(RunProtocol(settle_time=0.2, record_time=1.0, resolution=1.0))


@pytest.fixture(scope="module")
def planar_example(short_config_run):
    """examples/planar_bearings.toml through `gearsig run`, planar from the file's `fidelity` key (the short
    run of conftest.py, shared with tests/test_examples.py)."""
    code, stdout, stderr, out = short_config_run(PLANAR_BEARINGS)
    assert code == 0, stderr
    return json.loads(stdout), RunResult.load(out / "run.npz")


@SHARED_PLANAR_RUN
def test_planar_example_runs_planar_from_its_file(planar_example):
    summary, result = planar_example
    assert load_config(PLANAR_BEARINGS).fidelity == "planar"
    assert summary["fidelity"] == result.metadata["fidelity"] == "planar"
    assert 'fidelity = "planar"' in result.metadata["parameters_toml"]
    assert summary["mean_torque_Nm"] == pytest.approx(-26.0, rel=0.01)


@SHARED_PLANAR_RUN
def test_power_balance_of_the_planar_example(planar_example):
    """Carrier power in = electrical power out + copper losses + mesh, bearing and ring-support damping
    losses + the change of kinetic energy over the record, within 0.5 % (every term from the result)."""
    _, result = planar_example
    params = load_config(PLANAR_BEARINGS)
    s, t = result.series, result.time
    gen, gb = params.generator, params.gearbox
    sup = gb.supports
    n = gb.number_of_planets
    v = phase_voltages(params.grid, t)
    p_grid = -np.mean(v[:, 0] * s["i_sa"] + v[:, 1] * s["i_sb"] + v[:, 2] * s["i_sc"])
    p_copper = np.mean(gen.stator_resistance * (s["i_sa"] ** 2 + s["i_sb"] ** 2 + s["i_sc"] ** 2)
                       + gen.rotor_resistance * (s["i_ra"] ** 2 + s["i_rb"] ** 2 + s["i_rc"] ** 2))
    p_in = result.metadata["start"]["carrier_torque_Nm"] * np.mean(s["omega_carrier"])
    # mesh damping: the run's Σ c δ̇², checked against c (dδ/dt)² from the recorded deflections
    law = resolve_mesh_law(gb, gen.rotor_inertia)
    p_mesh = np.mean(s["P_mesh_damping"])
    dt = t[1] - t[0]
    p_mesh_check = sum(np.mean(law.damping_sp * np.gradient(s[f"delta_sp{i}"], dt) ** 2
                               + law.damping_rp * np.gradient(s[f"delta_rp{i}"], dt) ** 2) for i in range(n))
    # same order: the gradient of the 25 kHz samples misses what it cannot sample (at spectral radius 0.3 the
    # solver's δ̇ keeps more content above it: the run's value was 2.1 times the sampled one)
    assert p_mesh_check / 3.0 <= p_mesh <= 3.0 * p_mesh_check
    # bearings: F = k d + c ḋ, so the damping power c ḋ² = (F − k d)²/c
    p_bearings = 0.0
    members = [("sun", sup.sun), ("carrier", sup.carrier), ("ring", sup.ring)] + \
        [(f"planet{i}", sup.planet) for i in range(n)]
    for member, bearing in members:
        for axis in "xy":
            damping_force = s[f"F_bearing_{member}_{axis}"] - bearing.stiffness * s[f"delta_bearing_{member}_{axis}"]
            p_bearings += np.mean(damping_force ** 2) / bearing.damping
    p_ring = sup.ring_torsional_damping * np.mean(s["omega_ring"] ** 2)
    inertia = stage_inertia(gb, gen.rotor_inertia)

    def kinetic(k):  # rotations, and the planets carried round at radius a (their vibration energy is ~mJ)
        return 0.5 * (inertia.inertia_sun * s["omega_sun"][k] ** 2
                      + (inertia.inertia_carrier + n * inertia.mass_planet * gb.centre_distance ** 2)
                      * s["omega_carrier"][k] ** 2
                      + sum(inertia.inertia_planet * s[f"omega_planet{i}"][k] ** 2 for i in range(n))
                      + inertia.inertia_ring * s["omega_ring"][k] ** 2)
    p_kinetic = (kinetic(-1) - kinetic(0)) / (t[-1] - t[0])
    p_out = p_grid + p_copper + p_mesh + p_bearings + p_ring + p_kinetic
    assert p_grid > 0.8 * p_in and p_copper > 0
    assert p_out == pytest.approx(p_in, rel=5e-3)


@SHARED_PLANAR_RUN
def test_bearing_forces_are_in_the_result(planar_example):
    """Every elastic bearing's force and deflection, x and y, and their extremes in the metadata. The pins
    carry the carrier torque: the mean tangential pin force is T_c/(N a) (the carrier's torque balance)."""
    summary, result = planar_example
    params = load_config(PLANAR_BEARINGS)
    gb = params.gearbox
    n = gb.number_of_planets
    members = ["sun", "carrier", "ring"] + [f"planet{i}" for i in range(n)]
    extremes = result.metadata["bearing_force_N"]
    assert summary["bearing_force_N"] == extremes
    for member in members:
        for axis in "xy":
            force = result.series[f"F_bearing_{member}_{axis}"]
            assert result.series[f"delta_bearing_{member}_{axis}"].shape == force.shape == result.time.shape
            assert result.metadata["series_units"][f"F_bearing_{member}_{axis}"] == "N"
            # the series may be stored as float32 (results.py), and where the step is below the sampling
            # period (this file's modes make the step rule take 8e-6 s, 5 steps a sample) they are low-pass
            # filtered before decimation: their extremes may pass the solver samples' by the filter's ringing
            assert result.metadata["step_choice"]["divisor"] > 1
            tol = 1e-4 * (np.abs(force).max() + 1.0)
            assert extremes[f"{member}_{axis}"]["min"] <= force.min() + tol
            assert extremes[f"{member}_{axis}"]["max"] >= force.max() - tol
    t_c = result.metadata["start"]["carrier_torque_Nm"]
    theta_c = result.series["theta_carrier"]
    for i, psi in enumerate(gb.planet_angles):
        fx, fy = result.series[f"F_bearing_planet{i}_x"], result.series[f"F_bearing_planet{i}_y"]
        tangential = -fx * np.sin(theta_c + psi) + fy * np.cos(theta_c + psi)
        # F is the connector's k d + c ḋ with d = planet centre − pin. The carrier pushes its planets
        # forward against the meshes, so they lag their pins (d backward) and the pins hold the carrier
        # back by F: N a F_t balances the drive torque T_c on average
        assert np.mean(tangential) == pytest.approx(-t_c / (n * gb.centre_distance), rel=0.01)
    # equally spaced planets: the central members' bearings carry (almost) nothing
    pin = np.hypot(result.series["F_bearing_planet0_x"], result.series["F_bearing_planet0_y"]).mean()
    for member in ("sun", "carrier", "ring"):
        assert np.abs(result.series[f"F_bearing_{member}_x"]).max() < 1e-3 * pin


def test_fidelity_option_overrides_the_file(tmp_path):
    code, stdout, stderr = cli(["run", "--config", str(PLANAR_BEARINGS), "--fidelity", "torsional", *SHORT,
                                "--out", str(tmp_path / "tors"), "--json", "--quiet"])
    assert code == 0, stderr
    summary = json.loads(stdout)
    assert summary["fidelity"] == "torsional" and "bearing_force_N" not in summary
    with pytest.raises(ParameterError, match="fidelity"):
        run_drivetrain(get_preset("daneshi_far_2012"), RunProtocol(settle_time=0.02, record_time=0.1,
                                                                  resolution=10.0), fidelity="spatial")
    with pytest.raises(ParameterError, match="fidelity"):
        dataclasses.replace(get_preset("daneshi_far_2012"), fidelity="3d")


def test_sweep_runs_planar(tmp_path):
    out = tmp_path / "sweep"
    code, _, stderr = cli(["sweep", "--preset", "daneshi_far_2012", "--fidelity", "planar", "--vary", "load=1",
                           "--settle", "0.02", "--record", "0.04", "--resolution", "25", "--outputs", "lines",
                           "--out", str(out), "--quiet"])
    assert code == 0, stderr
    (case,) = [p for p in (out / "cases").iterdir() if p.is_dir()]
    summary = json.loads((case / "summary.json").read_text())
    assert summary["status"] == "ok", summary
    assert summary["summary"]["fidelity"] == "planar"
    assert summary["summary"]["mean_torque_Nm"] == pytest.approx(-26.0, rel=0.01)
    assert 'fidelity = "planar"' in (case / "parameters.toml").read_text()


def test_planar_stage_with_an_output_shaft_runs_like_the_torsional_one():
    """examples/shaft_to_generator.toml, planar (its bearings are rigid): the rotor behind the shaft on the
    planar sun's θ, the shaft's 'ends' inertia half on that θ; the same lines as the torsional run."""
    params = load_config(EXAMPLES / "shaft_to_generator.toml")
    protocol = RunProtocol(settle_time=0.02, record_time=0.1, resolution=10.0)
    torsional = run_drivetrain(params, protocol)
    # its supports are rigid: the unreduced model (translations and constraints) is what this checks
    planar = run_drivetrain(params, protocol, fidelity="planar", reduce_rigid_supports=False)
    assert planar.metadata["fidelity"] == "planar" and planar.metadata["planar_model"]["model"] == "planar"
    for a, b in zip(torsional.lines, planar.lines):
        assert b.level_db == pytest.approx(a.level_db, abs=0.5), (a.signal, a.name)
    assert planar.metadata["mean_speed_rpm"]["sun"] == pytest.approx(torsional.metadata["mean_speed_rpm"]["sun"],
                                                                      rel=1e-6)


# ------------------------------------------------------------- long planar runs: the absolute angles' rounding
def _carrier_turns_on(monkeypatch, turns: int):
    """Start the planar stage ``turns`` carrier turns on along its rigid motion: the same steady state (the
    carrier's pins in the same place, the mesh phase Z_r·turns whole cycles on; with turns a multiple of 17
    the sun and the 2-pole-pair rotor also turn whole turns, 52/17 per carrier turn), but with the large
    absolute angles a long run reaches."""
    import math

    import mbs_models.planar as planar
    original = planar.initial_state

    def shifted(gearbox, law, carrier_speed, carrier_torque):
        angles, speeds = original(gearbox, law, carrier_speed, carrier_torque)
        turn = 2.0 * math.pi * turns
        return [a + s / speeds[1] * turn for a, s in zip(angles, speeds)], speeds
    monkeypatch.setattr(planar, "initial_state", shifted)  # the planar builder's own reference to it
    return 2.0 * math.pi * turns * 52.0 / 17.0  # the sun's angle [rad]


def test_the_absolute_angle_tolerance_follows_the_rounding_floor():
    """The planar stage holds absolute angles: a mesh force cannot be resolved better than
    k̄ (rb_s + rb_p) Θ 2^-52, so Newton's tolerance must grow with the largest angle Θ of the run."""
    import math

    import exudyn as exu

    from coupling.drivetrain import add_drivetrain
    from coupling.run import _newton_tolerance
    from mbs_models.kinematics import absolute_angle_newton_tolerance
    params = load_config(PLANAR_BEARINGS)
    mbs = exu.SystemContainer().AddSystem()
    items = add_drivetrain(mbs, params, RunProtocol(), fidelity="planar")
    law = items.stage.law
    k = max(law.mean_stiffness_sp, law.mean_stiffness_rp)
    per_rad = math.sqrt(8) * k * (0.02375 + 0.01258) * 2.0 ** -52  # 4 planets: 8 meshes; Table II's radii
    assert absolute_angle_newton_tolerance(law, 6535.0) == pytest.approx(4 * per_rad * 6535.0, rel=1e-9)
    assert absolute_angle_newton_tolerance(law, 100.0) == 1e-4  # a short run keeps the usual 1e-4
    # the README's run (1 s + 10 s): the sun, fastest, turns 1565.35 rpm for 11 s
    sun_angle = 1565.35 * math.pi / 30 * 11.0
    tolerance = _newton_tolerance(RunProtocol(), items, mbs)
    assert tolerance == pytest.approx(4 * per_rad * sun_angle, rel=2e-3) and tolerance > 9e-4


def test_a_planar_run_at_large_angles_converges_with_that_tolerance(monkeypatch):
    """Measured cause of the README's planar run stopping at t = 7.38 s (Newton, residual 1.06e-4 against 1e-4):
    the same steady state 340 carrier turns on (the sun at 6535 rad, as after 40 s) does not converge
    at its first steps with the old fixed 1e-4, and runs with the tolerance above the floor."""
    from coupling.run import RunDiverged
    from mbs_models.kinematics import absolute_angle_newton_tolerance
    sun_angle = _carrier_turns_on(monkeypatch, 340)
    params = load_config(PLANAR_BEARINGS)
    # the separate flux equations, as in that run (the kernel form's Newton stops on its relative tolerance)
    # at the step of that run (the step rule would take 8e-6 s for this file's 1.19 kHz mode near 2 f_m)
    protocol = RunProtocol(settle_time=0.02, record_time=0.04, resolution=25.0, flux_equations="separate",
                           step_rule="fixed")
    with pytest.raises(RunDiverged, match="Newton did not converge"):
        run_drivetrain(params, dataclasses.replace(protocol, newton_absolute_tolerance=1e-4))
    import exudyn as exu

    from coupling.drivetrain import add_drivetrain
    law = add_drivetrain(exu.SystemContainer().AddSystem(), params, protocol, fidelity="planar").stage.law
    tolerance = absolute_angle_newton_tolerance(law, sun_angle * 1.01)
    result = run_drivetrain(params, dataclasses.replace(protocol, newton_absolute_tolerance=tolerance))
    statistics = result.metadata["solver_statistics"]
    assert statistics["steps"] == protocol.number_of_steps
    assert statistics["newton_iterations"] <= 2.1 * statistics["steps"]  # converges as at small angles
    assert abs(result.metadata["mean_torque_Nm"] + 26.0) < 0.05


# ------------------------------------------------------------- T_em in the planar mesh kernel (fast profile)
def _planar_fast_build():
    import exudyn as exu

    from coupling.drivetrain import add_drivetrain
    mbs = exu.SystemContainer().AddSystem()
    # the separate flux equations: T_em fused into the planar mesh kernel ('auto' carries the fluxes there too)
    protocol = RunProtocol(settle_time=0.0, record_time=0.01, resolution=100.0, solver_profile="fast",
                           kernels="python", flux_equations="separate")
    items = add_drivetrain(mbs, get_preset("daneshi_far_2012"), protocol, fidelity="planar",
                           reduce_rigid_supports=False)
    return mbs, items


def test_the_planar_kernel_carries_t_em_on_the_sun_rotation():
    """Fast profile, planar, generator on the sun: no T_em load; the connector's force is the meshes' kernel
    plus the generator's own torque formula T_em(θ_sun, ψ) on the sun's rotation (coordinate 2) and nothing
    else, at the start state and at a disturbed one; each call's state is recorded for the pre-step."""
    from mbs_models import kernels as _kernels
    mbs, items = _planar_fast_build()
    stage, generator = items.stage, items.generator
    assert generator.torque_load is None
    connector = stage.mesh_connectors[0]
    force = mbs.GetObjectParameter(connector, "forceUserFunction")
    force = force["function"] if isinstance(force, dict) else force
    desc = stage.law.description(fidelity="planar")
    desc["ring_body"] = stage.node_ring is not None
    meshes = _kernels.compile_kernels(desc, "python")
    mbs.Assemble()
    nodes = [int(n) for n in mbs.GetObjectParameter(connector, "nodeNumbers")]
    q0 = np.concatenate([np.ravel(mbs.GetNodeParameter(n, "initialCoordinates")) for n in nodes])
    v0 = np.concatenate([np.ravel(mbs.GetNodeParameter(n, "initialVelocities")) for n in nodes])
    rng = np.random.default_rng(3)
    for q, v in ((q0, v0), (q0 + 1e-7 * rng.standard_normal(q0.size), v0 + 1e-3 * rng.standard_normal(v0.size))):
        fused = np.array(force(mbs, 0.0, connector, q.tolist(), v.tolist()))
        alone = np.array(meshes.evaluate_force(0.0, q, v))
        torque = generator.torque(0.0, float(q[2]))
        assert abs(torque) > 20.0  # full load: T_em is about minus the rated 26 N m
        expected = alone.copy()
        expected[2] += torque
        np.testing.assert_allclose(fused, expected, rtol=1e-12, atol=1e-9 * abs(torque))
        assert stage.extra["last_call"][0] == 0.0 and list(stage.extra["last_call"][1]) == q.tolist()


def test_t_em_in_the_planar_kernel_leaves_the_line_table_unchanged(monkeypatch):
    """The same short planar run with T_em as a load of its own (the generator's LoadCoordinate, its user
    function reading the fluxes) and inside the mesh kernel: line tables within 0.01 dB, equal speeds."""
    from mbs_models.stage_planetary import PlanetaryModel
    # the separate flux equations: where T_em goes is their question ('auto' carries T_em with the fluxes)
    protocol = RunProtocol(settle_time=0.02, record_time=0.1, resolution=10.0, solver_profile="fast",
                           flux_equations="separate")
    params = get_preset("daneshi_far_2012")
    fused = run_drivetrain(params, protocol, fidelity="planar", reduce_rigid_supports=False)
    monkeypatch.setattr(PlanetaryModel, "can_fuse_output_torque", lambda self, items: items.fidelity == "torsional")
    load = run_drivetrain(params, protocol, fidelity="planar", reduce_rigid_supports=False)
    assert len(fused.lines) == len(load.lines) >= 11
    for a, b in zip(load.lines, fused.lines):
        assert (a.signal, a.name) == (b.signal, b.name)
        assert b.level_db == pytest.approx(a.level_db, abs=0.01), (a.signal, a.name, a.level_db, b.level_db)
    assert fused.metadata["mean_speed_rpm"]["sun"] == pytest.approx(load.metadata["mean_speed_rpm"]["sun"], rel=1e-9)


def test_the_planar_lu_solver_leaves_the_line_table_unchanged(monkeypatch):
    """A planar run on the fast profile solves with Eigen's dense LU; the same short run with Exudyn's EXUdense
    (the inverse) gives the same line table within 0.01 dB and the same Newton iterations."""
    import exudyn as exu

    import coupling.run as run_module
    chosen = []
    original = run_module.planar_linear_solver

    def spy(ss):
        original(ss)
        chosen.append(ss.linearSolver.solverType)
    monkeypatch.setattr(run_module, "planar_linear_solver", spy)
    protocol = RunProtocol(settle_time=0.02, record_time=0.1, resolution=10.0, solver_profile="fast")
    params = get_preset("daneshi_far_2012")
    lu = run_drivetrain(params, protocol, fidelity="planar", reduce_rigid_supports=False)
    assert chosen == [exu.LinearSolverType.EigenDense]
    monkeypatch.setattr(run_module, "planar_linear_solver", lambda ss: None)  # Exudyn's default, EXUdense
    inverse = run_drivetrain(params, protocol, fidelity="planar", reduce_rigid_supports=False)
    assert len(lu.lines) == len(inverse.lines) >= 11
    for a, b in zip(inverse.lines, lu.lines):
        assert (a.signal, a.name) == (b.signal, b.name)
        assert b.level_db == pytest.approx(a.level_db, abs=0.01), (a.signal, a.name, a.level_db, b.level_db)
    assert (lu.metadata["solver_statistics"]["newton_iterations"]
            == inverse.metadata["solver_statistics"]["newton_iterations"])
