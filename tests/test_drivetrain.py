"""The drive train end to end: gearbox + generator + drive in one Exudyn system.

Short forms run by default (CI); the paper's acceptance runs (1 s settle, 10 s record) are marked slow.
Sources of the numbers: docs/model.md sections 2, 6 and 7 (Daneshi-Far et al., ICEM 2012).
"""
import contextlib
import dataclasses
import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from coupling.cli import main
from coupling.paper import reproduce_paper
from coupling.presets import get_preset
from coupling.protocol import RunProtocol
from coupling.results import RunResult
from coupling.run import RunDiverged, run_drivetrain
from mbs_models.validation import ParameterError

PAPER = get_preset("daneshi_far_2012")
SHORT = dict(settle_time=0.2, record_time=2.0, resolution=0.5)


def cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    code, stdout, stderr = cli(["run", "--settle", "0.2", "--record", "2", "--out", str(out), "--json", "--quiet"])
    assert code == 0, stderr
    return json.loads(stdout), RunResult.load(out / "run.npz"), out


@pytest.fixture(scope="module")
def short_constant(tmp_path_factory):
    return run_drivetrain(PAPER, RunProtocol(stiffness="constant", **SHORT))


def lines_of(summary):
    return {(l["signal"], l["name"]): l for l in summary["lines"]}


def test_run_json_contract(short_run):
    summary, _, _ = short_run
    for key in ("mean_speed_sun_rpm", "mean_speed_carrier_rpm", "mean_torque_Nm", "lines", "wall_s"):
        assert key in summary
    # the step rule's choice: the paper's stage keeps the step it was given (its modes lie far above its lines)
    choice = summary["step_choice"]
    assert choice["divisor"] == 1 and choice["step_s"] == choice["largest_step_s"]
    assert abs(choice["worst_predicted_error_db"]) <= choice["limit_db"]
    for line in summary["lines"]:
        assert {"signal", "name", "predicted_hz", "found_hz", "level_db", "above_floor_db", "resolved", "group",
                "detected"} == set(line)
        assert line["detected"] is (line["above_floor_db"] >= 6.0)
        assert line["signal"] in ("torque", "current")
    names = {(l["signal"], l["name"]) for l in summary["lines"]}
    for name in ("f_sg", "f_p", "f_m", "2f_m", "3f_m"):
        assert ("torque", name) in names
    for name in ("fs-f_sg", "fs+f_sg", "fs-f_p", "fs+f_p", "fs-f_m", "fs+f_m"):
        assert ("current", name) in names


def test_run_writes_every_output(short_run):
    _, _, out = short_run
    for name in ("run.npz", "lines.csv", "torque_spectrum.png", "current_spectrum.png", "current_time.png"):
        assert (out / name).stat().st_size > 0
    assert not [p for p in out.iterdir() if p.name.endswith(".partial")]


def test_operating_point_matches_the_paper(short_run):
    """docs/model.md section 2 and the README: sun 1565.35 rpm, carrier 511.73 rpm, mean T_em −26.000 N·m at
    full load (measured on this 2 s record: 1565.3546, 511.7298, −25.99999), the sun at the equivalent
    circuit's speed for the rated 26 N·m."""
    from electrical.steady_state import speed_for_torque
    summary, result, _ = short_run
    assert summary["mean_speed_sun_rpm"] == pytest.approx(1565.35, abs=0.01)
    assert summary["mean_speed_sun_rpm"] == pytest.approx(
        speed_for_torque(PAPER.generator, PAPER.grid, PAPER.generator.rated_torque).speed_rpm, abs=0.01)
    assert summary["mean_speed_carrier_rpm"] == pytest.approx(511.73, abs=0.005)
    assert summary["mean_torque_Nm"] == pytest.approx(-26.000, abs=5e-4)  # the README's three decimals
    speeds = result.metadata["mean_speed_rpm"]
    # kinematics: ω_s/ω_c = 1 + rb_r/rb_s, planets ω_c (1 − rb_r/rb_p)
    assert speeds["sun"] / speeds["carrier"] == pytest.approx(1 + 48.90 / 23.75, rel=1e-6)
    assert speeds["planet0"] / speeds["carrier"] == pytest.approx(1 - 48.90 / 12.58, rel=1e-6)


def test_power_balance_of_the_run(short_run):
    """Drive power = electrical power into the grid + copper losses (steady state, mesh damping losses small)."""
    _, result, _ = short_run
    s = result.series
    gen = PAPER.generator
    p_grid = -(s["v_sa"] * s["i_sa"]).mean() * 3  # balanced: three equal phases on average
    p_cu = gen.stator_resistance * (s["i_sa"] ** 2 + s["i_sb"] ** 2 + s["i_sc"] ** 2).mean() + \
        gen.rotor_resistance * (s["i_ra"] ** 2 + s["i_rb"] ** 2 + s["i_rc"] ** 2).mean()
    p_drive = result.metadata["start"]["carrier_torque_Nm"] * s["omega_carrier"].mean()
    assert p_drive == pytest.approx(p_grid + p_cu, rel=5e-3)


def test_gearbox_lines_in_torque_and_current(short_run):
    summary, _, _ = short_run
    lines = lines_of(summary)
    for key in [("torque", "f_m"), ("torque", "2f_m"), ("torque", "3f_m"), ("current", "fs-f_m"), ("current", "fs+f_m")]:
        line = lines[key]
        assert abs(line["found_hz"] - line["predicted_hz"]) <= 0.5 + 1e-9, key
        assert line["above_floor_db"] >= 20, key
    # The rotation lines sit 1.5 Hz apart: 0.5 Hz bins find them, the floor band holds their neighbours;
    # their heights are checked by the slow acceptance test with 0.1 Hz bins.
    for key in [("torque", "f_sg"), ("torque", "f_p"), ("current", "fs-f_p"), ("current", "fs+f_p"),
                ("current", "fs-f_sg"), ("current", "fs+f_sg")]:
        line = lines[key]
        assert abs(line["found_hz"] - line["predicted_hz"]) <= 0.5 + 1e-9, key
    assert lines[("torque", "f_p")]["above_floor_db"] >= 6


def test_mesh_frequency_of_the_mesh_force(short_run):
    """The mesh force oscillates at f_m = Z_r f_carrier."""
    _, result, _ = short_run
    force = result.series["F_sp0"]
    spectrum = np.abs(np.fft.rfft((force - force.mean()) * np.hanning(force.size)))
    f = np.fft.rfftfreq(force.size, 1 / result.sample_rate)
    f_m = 70 * result.metadata["mean_speed_rpm"]["carrier"] / 60
    low = f < 1.5 * f_m  # above, the harmonics excite the sun-carrier mode near 8-10 kHz (docs/model.md section 3)
    assert f[low][np.argmax(spectrum[low])] == pytest.approx(f_m, abs=0.5)
    strongest = f[np.argmax(spectrum)]
    assert strongest / f_m == pytest.approx(round(strongest / f_m), abs=1e-3)  # a mesh harmonic
    assert min(result.metadata["min_mesh_force_N"].values()) > 0  # reported for every mesh
    assert len(result.metadata["min_mesh_force_N"]) == 6


def test_constant_stiffness_removes_mesh_sidebands(short_run, short_constant):
    """docs/model.md section 7 (Fig. 7c): with constant stiffness the mesh sidebands go, the sun ones stay."""
    varying = lines_of(short_run[0])
    constant = {(l.signal, l.name): l for l in short_constant.lines}
    for name in ("fs-f_m", "fs+f_m"):
        assert varying[("current", name)]["level_db"] - constant[("current", name)].level_db >= 40
    for name in ("fs-f_sg", "fs+f_sg"):
        assert abs(varying[("current", name)]["level_db"] - constant[("current", name)].level_db) < 3


def test_result_exports(short_run, tmp_path):
    from scipy.io import loadmat
    _, result, _ = short_run
    result.to_mat(tmp_path / "r.mat")
    m = loadmat(tmp_path / "r.mat")
    assert np.allclose(m["T_em"].ravel(), result.series["T_em"])
    assert "parameters_toml" in result.metadata and "versions" in result.metadata
    assert result.metadata["solver_statistics"]["steps"] == RunProtocol(**SHORT).number_of_steps


def test_bad_input_is_refused_before_running(tmp_path):
    with pytest.raises(ParameterError, match="1/resolution"):
        RunProtocol(record_time=5.0, resolution=0.1)
    with pytest.raises(ParameterError, match="twice the highest line"):
        run_drivetrain(PAPER, RunProtocol(sample_rate=2500.0, step=4e-5, **SHORT))
    with pytest.raises(ParameterError, match="pull-out"):
        run_drivetrain(PAPER, RunProtocol(load=5.0, **SHORT))
    with pytest.raises(ParameterError, match="too coarse"):
        run_drivetrain(PAPER, RunProtocol(step=1e-4, sample_rate=10000.0, **SHORT))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = cli(["run", "--out", str(blocker / "sub"), "--quiet", "--settle", "0.2", "--record", "2"])
    assert code == 2 and "--out" in err and "cannot be written" in err


def test_default_protocol_passes_the_default_time_step_check():
    """One rule in one place: check_time_step's own default admits the run's default step
    at full load and at the generator's rated speed, and the run uses that same default."""
    import inspect

    import coupling.run
    from electrical.steady_state import speed_for_torque
    from mbs_models.kinematics import STEPS_PER_HARMONIC_PERIOD, carrier_speed_from_sun, check_time_step
    protocol = RunProtocol()
    gb = PAPER.gearbox
    shaft_torque = PAPER.generator.rated_torque
    for sun_speed in (speed_for_torque(PAPER.generator, PAPER.grid, shaft_torque).speed,
                      PAPER.generator.rated_speed * math.pi / 30):
        limit = check_time_step(gb, protocol.step, carrier_speed_from_sun(gb, sun_speed))
        assert limit >= protocol.step
    assert inspect.signature(check_time_step).parameters["steps_per_period"].default == STEPS_PER_HARMONIC_PERIOD
    assert not hasattr(coupling.run, "STEPS_PER_HARMONIC_PERIOD")


def test_divergence_stops_with_time_and_member_and_writes_nothing(tmp_path):
    # explicit RK44 is unstable at this step for the planets' tens-of-kHz modes (docs/model.md section 6.2)
    with pytest.raises(RunDiverged) as e:
        run_drivetrain(PAPER, RunProtocol(solver="rk44", step=2.5e-5, sample_rate=20000.0, settle_time=0.1,
                                          record_time=0.5, resolution=2.0))
    assert 0 < e.value.time < 0.1 and e.value.member
    # the message names the cause (RK44 above its stability limit 2√2/ω_max, ω_max the stage's highest
    # mode) and the remedy; the limit from the highest natural frequency, computed here independently
    from mbs_models.modes import stage_modes
    f_max = max(stage_modes(PAPER.gearbox, sun_extra_inertia=PAPER.generator.rotor_inertia).natural_frequencies_hz)
    limit = 2 * math.sqrt(2) / (2 * math.pi * f_max)
    assert 0.9e-5 < limit < 1.1e-5  # the paper's 45 kHz planet modes
    assert "RK44" in e.value.cause and f"{limit:.3g} s" in e.value.cause
    assert "generalized_alpha" in e.value.remedy and f"--step {limit:.2g}" in e.value.remedy
    out = tmp_path / "new" / "out"  # neither exists: the failed run must not leave them behind empty
    code, _, err = cli(["run", "--solver", "rk44", "--step", "2.5e-5", "--sample-rate", "20000", "--settle", "0.1",
                        "--record", "0.5", "--out", str(out), "--quiet"])
    assert code == 3 and "diverged at t =" in err and "nothing was written" in err and "Remedy:" in err
    assert list(tmp_path.iterdir()) == []
    kept = tmp_path / "kept"  # a directory that was there before stays, with what it held
    kept.mkdir()
    (kept / "mine.txt").write_text("x")
    code, _, _ = cli(["run", "--solver", "rk44", "--step", "2.5e-5", "--sample-rate", "20000", "--settle", "0.1",
                      "--record", "0.5", "--out", str(kept), "--quiet"])
    assert code == 3 and [p.name for p in kept.iterdir()] == ["mine.txt"]


def test_run_without_out_writes_nothing(tmp_path, monkeypatch):
    """`gearsig run` writes files only when asked (--out): without it, even with --json --quiet, the
    current directory stays as it was and the summary is printed."""
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(["run", "--settle", "0.02", "--record", "0.1", "--resolution", "10", "--json", "--quiet"])
    assert code == 0, err
    assert json.loads(out)["mean_speed_sun_rpm"] > 1500 and list(tmp_path.iterdir()) == []
    code, out, err = cli(["run", "--settle", "0.02", "--record", "0.1", "--resolution", "10"])
    assert code == 0 and "f_m" in out and "nothing written" in err and "--out" in err
    assert list(tmp_path.iterdir()) == []
    code, _, err = cli(["run", "--mat", "--quiet"])
    assert code == 2 and "--mat" in err and "--out" in err
    code, _, err = cli(["run", "--no-figures", "--quiet"])
    assert code == 2 and "--no-figures" in err and "--out" in err


def test_run_without_figures_writes_the_data_and_the_same_table(tmp_path):
    """--no-figures leaves the PNG figures out and nothing else: the same run.npz series and line table as
    the run with them."""
    short = ["run", "--settle", "0.02", "--record", "0.1", "--resolution", "10", "--quiet"]
    tables = []
    for name, extra in (("with", []), ("without", ["--no-figures"])):
        code, out, err = cli([*short, "--out", str(tmp_path / name), *extra])
        assert code == 0, err
        tables.append(out)
    assert sorted(p.name for p in (tmp_path / "without").iterdir()) == ["lines.csv", "run.npz"]
    assert {"torque_spectrum.png", "current_spectrum.png", "current_time.png"} <= {
        p.name for p in (tmp_path / "with").iterdir()}
    assert tables[0] == tables[1]
    assert (tmp_path / "with" / "lines.csv").read_text() == (tmp_path / "without" / "lines.csv").read_text()
    with_figures, without = RunResult.load(tmp_path / "with" / "run.npz"), RunResult.load(tmp_path / "without" / "run.npz")
    assert np.array_equal(with_figures.series["T_em"], without.series["T_em"])


def test_paper_command_short_form(tmp_path):
    protocol = RunProtocol(settle_time=0.05, record_time=0.5, resolution=2.0)
    written = reproduce_paper(PAPER, tmp_path, workers=2, protocol=protocol, loads=(0.5, 1.0))
    for key in ("fig6", "fig7a", "fig7b", "fig7c", "fig8", "fig9", "report", "lines_vs_load"):
        assert written[key].exists(), key
    report = (tmp_path / "report.md").read_text()
    assert "597.3" in report and "547.4" in report and "Constant mesh stiffness" in report
    assert "Failed cases" not in report


# ----------------------------------------------------------------------------------- the paper's acceptance
@pytest.fixture(scope="module")
def full_runs():
    varying = run_drivetrain(PAPER, RunProtocol())
    constant = run_drivetrain(PAPER, RunProtocol(stiffness="constant"))
    return varying, constant


@pytest.mark.slow
def test_acceptance_full_load(full_runs):
    varying, constant = full_runs
    speeds = varying.metadata["mean_speed_rpm"]
    assert speeds["sun"] == pytest.approx(1565, abs=3)
    assert speeds["carrier"] == pytest.approx(512, abs=1)
    assert varying.metadata["mean_torque_Nm"] == pytest.approx(-26, rel=0.01)
    for name in ("f_sg", "f_p", "f_m", "3f_m"):
        line = varying.line("torque", name)
        assert abs(line.found_hz - line.predicted_hz) <= 0.3 and line.above_floor_db >= 20, line
    for name in ("fs-f_sg", "fs+f_sg", "fs-f_p", "fs+f_p", "fs-f_m", "fs+f_m"):
        line = varying.line("current", name)
        assert abs(line.found_hz - line.predicted_hz) <= 0.3 and line.above_floor_db >= 20, line
    for name in ("fs-f_m", "fs+f_m"):
        assert varying.line("current", name).level_db - constant.line("current", name).level_db >= 40
    for name in ("fs-f_sg", "fs+f_sg"):
        assert constant.line("current", name).above_floor_db >= 20


def test_fast_path_gives_the_reference_path_answer():
    """The 'fast' solver profile (fused user functions, analytic Jacobian, matrix flux equations) against
    the 'reference' profile (one Python user function per part) at the same step, sample by sample; 0.55 s of
    simulated time (the reference path's readable functions take about 0.2 ms a step), whose 2 Hz bins leave
    the three mesh lines 20 dB or more above their floor."""
    brief = dict(settle_time=0.05, record_time=0.5, resolution=2.0)
    fast = run_drivetrain(PAPER, RunProtocol(**brief))
    reference = run_drivetrain(PAPER, RunProtocol(solver_profile="reference", **brief))
    assert fast.metadata["protocol"]["solver_profile"] == "fast"
    assert fast.metadata["solver_statistics"]["solver_path"] == "fast"
    assert reference.metadata["solver_statistics"]["solver_path"] == "reference"
    # the default fast path evaluates the mesh law with the generated kernels (mbs_models.kernels)
    assert fast.metadata["solver_statistics"]["kernels"] in ("numba", "c", "python")
    assert reference.metadata["solver_statistics"]["kernels"] == "none"
    assert fast.metadata["solver_statistics"]["newton_iterations"] < reference.metadata["solver_statistics"][
        "newton_iterations"]
    # the fast profile's fluxes in the kernel take one Newton iteration a step (relative tolerance 1e-4), which
    # leaves about 3e-6 of the mean torque (1e-8: 1e-11, two iterations; coupling.solver_settings)
    assert fast.metadata["mean_torque_Nm"] == pytest.approx(reference.metadata["mean_torque_Nm"], rel=5e-6)
    compared = 0
    for a, b in zip(fast.lines, reference.lines):
        assert (a.signal, a.name) == (b.signal, b.name)
        if min(a.above_floor_db, b.above_floor_db) >= 20.0:  # a line in the window's skirt is not data
            assert abs(a.level_db - b.level_db) <= 0.05, (a, b)
            compared += 1
    assert compared >= 3
    assert np.max(np.abs(fast.series["T_em"] - reference.series["T_em"])) < 1e-4 * 26.0


@pytest.mark.slow
def test_spectra_converged_in_step_and_sampling_rate(full_runs):
    """Halving the step (twice) and doubling the output rate change no listed line by more than 0.5 dB; the
    reference solver path, the same equations at the same step, none by more than the 0.02 dB that
    --solver-profile's help claims (measured 0.011 dB: the fast profile's fluxes in the kernel, 0.012 dB from
    the separate form's table; 0.001 dB with the separate flux equations)."""
    base = full_runs[0]
    for changed, within in ((RunProtocol(step=2e-5), 0.5), (RunProtocol(step=1e-5), 0.5),
                            (RunProtocol(step=2e-5, sample_rate=50000.0), 0.5),
                            (RunProtocol(solver_profile="reference"), 0.02)):
        other = run_drivetrain(PAPER, changed)
        for a, b in zip(base.lines, other.lines):
            assert (a.signal, a.name) == (b.signal, b.name)
            assert abs(a.level_db - b.level_db) <= within, (changed, a, b)


def test_batch_keeps_finished_cases_when_one_fails(tmp_path):
    from coupling.study import Case, run_cases
    tiny = RunProtocol(settle_time=0.05, record_time=0.2, resolution=5.0)
    cases = [Case("fine", PAPER, tiny), Case("impossible", PAPER, dataclasses.replace(tiny, load=5.0))]
    outcomes = run_cases(cases, tmp_path, workers=1)
    assert [o.name for o in outcomes] == ["fine", "impossible"]
    assert outcomes[0].ok and (tmp_path / "fine" / "run.npz").exists()
    assert not outcomes[1].ok and "pull-out" in outcomes[1].error
    assert not (tmp_path / "impossible").exists()


def _wave_phase_drift(result, params) -> float:
    """Change [cycles] of the phase difference between planet 0's sun-side and ring-side stiffness waves,
    between the first and the last second of the record: each wave's f_m component by complex demodulation
    of the stiffness the law gives on the recorded angles."""
    from mbs_models.kinematics import resolve_mesh_law
    law = resolve_mesh_law(params.gearbox, params.generator.rotor_inertia)
    t = result.time
    phi = law.mesh_phase(result.series["theta_carrier"])
    k_sp = law.meshes_sp[0].stiffness_at(phi - law.gamma_sp[0])
    k_rp = law.meshes_rp[0].stiffness_at(phi - law.gamma_rp[0])
    f_m = result.metadata["characteristic_frequencies_hz"]["f_m"]

    def phase(k, window):
        z = np.sum((k[window] - k[window].mean()) * np.exp(-2j * np.pi * f_m * t[window]))
        return np.angle(z) / (2 * np.pi)
    first = t < t[0] + 1.0
    last = t > t[-1] - 1.0
    difference = [(phase(k_sp, w) - phase(k_rp, w) + 0.5) % 1.0 - 0.5 for w in (first, last)]
    return abs(difference[1] - difference[0])


def test_both_meshes_of_a_planet_advance_at_one_rate(short_run):
    """The sun- and ring-side waves of a planet keep their phase difference (teeth are counted);
    with Table II's radii, counting the sun's teeth drifted 6e-5 of the rate, 0.07 cycles over this 2 s."""
    _, result, _ = short_run
    assert _wave_phase_drift(result, PAPER) < 2e-4


@pytest.mark.slow
def test_both_meshes_of_a_planet_advance_at_one_rate_over_ten_seconds():
    result = run_drivetrain(PAPER, RunProtocol())
    assert _wave_phase_drift(result, PAPER) < 1e-3


def test_every_series_has_its_unit(short_run):
    _, result, _ = short_run
    units = result.metadata["series_units"]
    assert units["T_em"] == "N·m" and units["i_sa"] == "A" and units["omega_sun"] == "rad/s"
    assert units["F_sp0"] == "N" and units["delta_rp2"] == "m" and units["theta_carrier"] == "rad"
    assert all(units[name] for name in result.series), [n for n in result.series if not units[n]]


def test_rotor_friction_is_in_the_start_and_the_balance():
    """The start includes the rotor's friction −f ω_s: the generator carries the sun torque less f ω_s from the
    first step (no start transient), and T_em + T_sun − f ω_s = 0 on average."""
    from coupling.describe import rated_carrier_torque
    gb = PAPER.gearbox
    params = dataclasses.replace(PAPER, generator=dataclasses.replace(PAPER.generator, friction=0.005))
    result = run_drivetrain(params, RunProtocol(settle_time=0.02, record_time=0.1, resolution=10))
    omega = result.metadata["mean_speed_rpm"]["sun"] * math.pi / 30
    sun_torque = rated_carrier_torque(PAPER) * gb.sun.base_radius / (gb.sun.base_radius + gb.ring.base_radius)
    assert result.metadata["mean_torque_Nm"] == pytest.approx(-(sun_torque - 0.005 * omega), rel=2e-4)
    assert result.metadata["start"]["torque_Nm"] == pytest.approx(result.metadata["mean_torque_Nm"], rel=2e-4)
