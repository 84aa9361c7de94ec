"""Faults on any stage of a chain (docs/model.md sections 9 and 10): the ``stage`` key, a parallel stage's
pinion and wheel tooth faults, the modifiers on the right stage's meshes, the stage-prefixed fault lines,
the CLI and sweep paths, the refusals, and the composition with a wind rotor drive."""
from __future__ import annotations

import contextlib
import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest

from coupling.config import load_config
from coupling.protocol import RunProtocol
from mbs_models.faults import (CarrierEccentricity, Pitting, PlanetPositionError, SunEccentricity, ToothCrack,
                               chain_fault_modifiers, gearbox_fault_modifiers, modified_stiffness)
from mbs_models.gearbox import PlanetaryStageSpec
from mbs_models.parallel import pair_stiffness_object
from mbs_models.validation import ParameterError

ROOT = Path(__file__).resolve().parents[1]
GRC = ROOT / "examples" / "grc_750kw.toml"


@pytest.fixture(scope="module")
def grc():
    return load_config(GRC)


def _crack(gear="pinion", tooth=0, loss=0.3, stage=2):
    return ToothCrack(gear, tooth, stiffness_loss=loss, stage=stage)


def _pair_constants(stage):
    """ε and the pair stiffness of a parallel stage computed here from its data (module, helix, tips, face width):
    ε_α from the path of contact, ε_β = b tan β_b / p_bt, K_min from the mesh setting, and each of the ε pairs'
    stiffness K_min ε_α / (ε cos β_b) (the mean contact-line length ε_α b / cos β_b of the helical mesh)."""
    beta = stage.helix_angle
    alpha_t = math.atan(math.tan(stage.reference_pressure_angle) / math.cos(beta))
    m_t = stage.module / math.cos(beta)
    rb = [0.5 * m_t * z * math.cos(alpha_t) for z in (stage.pinion.teeth, stage.wheel.teeth)]
    ra = [0.5 * m_t * z + stage.module for z in (stage.pinion.teeth, stage.wheel.teeth)]
    a = sum(rb) / math.cos(alpha_t)
    p_bt = 2 * math.pi * rb[0] / stage.pinion.teeth
    path = math.sqrt(ra[0] ** 2 - rb[0] ** 2) + math.sqrt(ra[1] ** 2 - rb[1] ** 2) - a * math.sin(alpha_t)
    beta_b = math.atan(math.tan(beta) * math.cos(alpha_t))
    eps_alpha = path / p_bt
    eps = eps_alpha + stage.material.face_width * math.tan(beta_b) / p_bt
    return eps, stage.mesh.k_min * eps_alpha / (eps * math.cos(beta_b))


# ------------------------------------------------------------------------------------------ modifiers (no Exudyn)
def test_pinion_and_wheel_cracks_land_on_their_stage_with_period_offset_width(grc):
    """A stage-2 pinion tooth: one stiffness pulse on stage 2's pair, period Z_pinion, offset the tooth, width ε
    of that pair, height λ K_1; a stage-3 wheel tooth: period Z_wheel on stage 3; stage 1 untouched."""
    chain = grc.gearbox
    s2, s3 = chain.stages[1], chain.stages[2]
    mods = chain_fault_modifiers([_crack("pinion", 5, 0.3, 2), _crack("wheel", 7, 0.2, 3)], chain)
    assert sorted(mods) == [2, 3]
    for stage, number, gear, tooth, loss in ((s2, 2, "pinion", 5, 0.3), (s3, 3, "wheel", 7, 0.2)):
        eps, k1 = _pair_constants(stage)
        (pulse,) = mods[number]["pair"]
        assert pulse["kind"] == "stiffness_pulse"
        assert pulse["period"] == getattr(stage, gear).teeth
        assert pulse["offset"] == tooth
        assert pulse["width"] == pytest.approx(eps, rel=1e-6)
        assert pulse["shape"]["height"] == pytest.approx(loss * k1)
    # the law: k drops by λ K_1 exactly while pinion tooth 5 is engaged, x mod 23 ∈ [5, 5 + ε), nowhere else
    eps, k1 = _pair_constants(s2)
    healthy = pair_stiffness_object("rectangular", k1, eps)
    x = np.linspace(0.0, 3 * 23.0, 69001)
    drop = healthy(x) - modified_stiffness(x, healthy, mods[2]["pair"])
    s = np.mod(x - 5.0, 23.0)
    assert np.allclose(drop[(s > 0.05) & (s < eps - 0.05)], 0.3 * k1)
    assert np.all(drop[(s > eps + 0.05) & (s < 23.0 - 0.05)] == 0.0)


def test_planetary_stage_of_a_chain_takes_the_single_stage_modifiers(grc):
    """A planet crack and a pin error on stage 1 of the chain are that stage's own modifiers (as the stage alone
    would give them); pitting on a stage-2 wheel tooth gives a stiffness box and a TE box over the middle of the
    engagement."""
    chain = grc.gearbox
    gb = chain.stages[0].gearbox
    planet = ToothCrack("planet1", 3, stiffness_loss=0.4)  # no stage key: stage 1
    pin = PlanetPositionError(2, 20e-6, stage=1)
    mods = chain_fault_modifiers([planet, pin, Pitting("wheel", 4, 0.25, width=0.5, te_depth=5e-6, stage=2)], chain)
    assert mods[1] == gearbox_fault_modifiers([planet, pin], gb)
    assert set(mods[1]) == {(1, "sp"), (1, "rp"), (2, "sp"), (2, "rp")}
    eps, k1 = _pair_constants(chain.stages[1])
    box, te = mods[2]["pair"]
    assert (box["kind"], te["kind"]) == ("stiffness_pulse", "te_pulse")
    assert box["period"] == te["period"] == 82
    assert box["offset"] == pytest.approx(4 + 0.25 * eps, rel=1e-6) and box["width"] == pytest.approx(0.5 * eps, rel=1e-6)
    assert box["shape"]["height"] == pytest.approx(0.25 * k1) and te["shape"]["height"] == 5e-6


def test_refusals_name_the_key_the_value_and_the_rule(grc):
    single = load_config(ROOT / "examples" / "sun_crack.toml")
    cases = [
        (grc, _crack(stage=4), r"faults\[0\]\.stage.*4.*3 stages"),
        (grc, _crack(stage=2, tooth=23), r"faults\[0\]\.tooth.*23.*pinion has 23 teeth"),
        (grc, PlanetPositionError(0, 1e-5, stage=2), r"faults\[0\]\.kind.*planet_position_error.*planetary stage"),
        (grc, SunEccentricity(1e-5, stage=3), r"faults\[0\]\.kind.*sun_eccentricity.*planetary stage"),
        (grc, CarrierEccentricity(1e-5, stage=2), r"faults\[0\]\.kind.*carrier_eccentricity"),
        (grc, ToothCrack("sun", 0, stiffness_loss=0.3, stage=3), r"faults\[0\]\.gear.*'sun'.*'pinion' and 'wheel'"),
        (grc, _crack("pinion", stage=1), r"faults\[0\]\.gear.*'pinion'.*stage 1 \(planetary\)"),
        (grc, _crack("wheel", stage=None), r"faults\[0\]\.gear.*'wheel'"),
        (grc, ToothCrack("pinion", 0, depth=1e-3, stage=2), r"faults\[0\]\.depth.*stiffness_loss"),
        (single, ToothCrack("sun", 0, stiffness_loss=0.3, stage=2), r"faults\[0\]\.stage.*2.*only stage 1"),
        (single, _crack("pinion", stage=None), r"faults\[0\]\.gear.*'pinion'"),
    ]
    for params, fault, message in cases:
        with pytest.raises(ParameterError, match=message):
            dataclasses.replace(params, faults=(fault,))
    with pytest.raises(ParameterError, match=r"stage.*0.*stage number"):
        ToothCrack("pinion", 0, stiffness_loss=0.3, stage=0)
    with pytest.raises(ParameterError, match=r"gear.*'gear'"):
        ToothCrack("gear", 0, stiffness_loss=0.3)


def test_chain_fault_lines_are_named_with_their_stage(grc):
    """The fault lines of a faulty stage carry its prefix: f_pinf = f_m2/Z_pinion (= the stage-2 pinion's
    rotation), f_whf = f_m3/Z_wheel, a planetary stage's f_sf = N f_m1/Z_s; i_sa sidebands fs±sK.…"""
    from coupling.fault_lines import chain_fault_line_specs
    from coupling.lines import check_lines, current_sidebands
    from coupling.run import chain_line_specs
    chain = grc.gearbox
    w_in = 2.4  # rad/s on the carrier
    faults = (_crack("pinion", 0, 0.3, 2), _crack("wheel", 1, 0.3, 3), ToothCrack("sun", 0, stiffness_loss=0.3))
    lines = {s.name: s.frequency_hz for s in chain_fault_line_specs(chain, faults, input_speed=w_in)}
    s1, s2, s3 = chain.stages
    f_c = w_in / (2 * math.pi)
    f_sun = f_c * (1 + 99 / 21)
    f_m1, f_m2 = 99 * f_c, 82 * f_sun
    f_m3 = 88 * f_sun * 82 / 23
    assert lines["s1.f_sf"] == pytest.approx(3 * f_m1 / 21, rel=1e-3)
    assert lines["s2.f_pinf"] == pytest.approx(f_m2 / 23, rel=1e-3)
    assert lines["s2.3f_pinf"] == pytest.approx(3 * f_m2 / 23, rel=1e-3)
    assert lines["s2.f_m-f_pinf"] == pytest.approx(f_m2 - f_m2 / 23, rel=1e-3)
    assert lines["s3.f_whf"] == pytest.approx(f_m3 / 88, rel=1e-3)
    assert not any(name.startswith(("f_", "2f_", "s2.f_whf", "s3.f_pinf")) for name in lines)
    sides = current_sidebands([s for s in chain_fault_line_specs(chain, faults, input_speed=w_in)], 60.0)
    assert "fs-s2.f_pinf" in sides and "fs+s3.f_whf" in sides
    # a healthy chain lists nothing, or every family of every stage with --fault-lines all; names stay unique
    params = dataclasses.replace(grc, faults=())
    assert chain_fault_line_specs(chain, (), input_speed=w_in) == []
    every = chain_line_specs(params, input_speed=w_in, fault_lines="all")
    check_lines(every)
    names = {s.name for s in every}
    assert {"s1.f_pf", "s1.f_rf", "s1.f_c", "s2.f_pinf", "s2.f_whf", "s3.f_pinf", "s3.f_whf"} <= names


def test_cli_fault_and_sweep_severity_on_a_chain(grc):
    """``--fault tooth_crack:stage=2,gear=pinion,...`` parses to a stage-2 fault; ``faults[0].severity`` sweeps
    its stiffness_loss; the sweep's cases carry the modifier of each severity."""
    from coupling.commands.common import parse_fault
    from coupling.sweep import plan_sweep
    fault = parse_fault("tooth_crack:stage=2,gear=pinion,tooth=0,stiffness_loss=0.3")
    assert fault == _crack("pinion", 0, 0.3, 2)
    with pytest.raises(ParameterError, match="stage"):
        parse_fault("tooth_crack:stage=two,gear=pinion,tooth=0,stiffness_loss=0.3")
    params = dataclasses.replace(grc, faults=(fault,))
    points = plan_sweep(params, {"faults[0].severity": [0.0, 0.2, 0.4]},
                        RunProtocol(settle_time=0.02, record_time=0.2, resolution=5.0))
    losses = [p.case.params.faults[0].stiffness_loss for p in points]
    assert losses == [0.0, 0.2, 0.4]
    k1 = _pair_constants(grc.gearbox.stages[1])[1]
    heights = [chain_fault_modifiers(p.case.params.faults, p.case.params.gearbox)[2]["pair"][0]["shape"]["height"]
               for p in points]
    assert heights == pytest.approx([0.0, 0.2 * k1, 0.4 * k1])


# ------------------------------------------------------------------------------------------ runs
def test_stage_2_pinion_crack_short_grc_run(grc):
    """The law the run builds carries the modifier on stage 2 only; a short run runs, reports the fault and
    lists the stage-2 fault lines."""
    import exudyn as exu

    from coupling.drivetrain import add_drivetrain
    from coupling.run import run_drivetrain
    faulty = dataclasses.replace(grc, faults=(_crack(),))
    protocol = RunProtocol(settle_time=0.02, record_time=0.2, resolution=5.0)
    items = add_drivetrain(exu.SystemContainer().AddSystem(), faulty, protocol)
    stage_2 = items.gearbox.stage_2
    assert [m.description() for m in stage_2.law.mesh.modifiers] == chain_fault_modifiers(faulty.faults, grc.gearbox)[2]["pair"]
    assert items.gearbox.stage_1.law.healthy and not items.gearbox.stage_3.law.mesh.modifiers
    result = run_drivetrain(faulty, protocol)
    assert result.metadata["faults"][0]["stage"] == 2 and result.metadata["faults"][0]["gear"] == "pinion"
    names = {(l.signal, l.name) for l in result.lines}
    assert {("torque", "s2.f_pinf"), ("torque", "s2.2f_pinf"), ("current", "fs-s2.f_pinf")} <= names
    assert all(l.group == "fault" for l in result.lines if "pinf" in l.name)
    assert np.isfinite(result.series["T_em"]).all()


def _rises(settle, record, step_rule="accuracy"):
    """{(signal, name): (rise over the healthy run at the same bin [dB], B's height above its floor [dB], B's
    line)} of every fault line, from gearsig compare's table (coupling.compare.compare_results)."""
    from coupling.compare import compare_results
    from coupling.run import run_drivetrain
    params = load_config(GRC)
    protocol = RunProtocol(settle_time=settle, record_time=record, resolution=1.0 / record, step_rule=step_rule)
    healthy = run_drivetrain(params, protocol)
    faulty = run_drivetrain(dataclasses.replace(params, faults=(_crack(),)), protocol)
    table = {(l.signal, l.name): l for l in faulty.lines}
    return {(c.signal, c.name): (c.rise_db, c.above_floor_b_db, table[(c.signal, c.name)])
            for c in compare_results(healthy, faulty).lines}


def test_pinion_crack_line_rises_short():
    """Short form (0.4 s record, 2.5 Hz bins), through the compare table: the crack's harmonics 2f_pinf and
    3f_pinf rise ≥ 10 dB (at the given 4e-5 s: a 10 dB rise is not a matter of the step rule's 0.1 dB)."""
    rises = _rises(0.05, 0.4, step_rule="fixed")
    assert {name for _, name in rises} == {"s2.f_pinf", "s2.2f_pinf", "s2.3f_pinf", "s2.f_m-f_pinf", "s2.f_m+f_pinf",
                                           "s2.f_m-2f_pinf", "s2.f_m+2f_pinf", "fs-s2.f_pinf", "fs+s2.f_pinf"}
    assert rises[("torque", "s2.2f_pinf")][0] >= 10.0 and rises[("torque", "s2.3f_pinf")][0] >= 10.0


@pytest.mark.slow
def test_pinion_crack_lines_rise_10_db():
    """1 s settle, 2 s record: a 30 % stiffness loss on stage 2's pinion tooth 0 raises 2f_pinf, 3f_pinf and the
    mesh sidebands f_m2 ± f_pinf in T_em ≥ 10 dB over the healthy run, 20 dB above the floor. (f_pinf itself
    is the pinion's rotation line s2.f_out, where the healthy run's once-per-turn transmission error already
    puts a line: it is marked unresolved.)"""
    rises = _rises(1.0, 2.0)
    for name in ("s2.2f_pinf", "s2.3f_pinf", "s2.f_m-f_pinf", "s2.f_m+f_pinf"):
        rise, height, _ = rises[("torque", name)]
        assert rise >= 10.0 and height >= 20.0, (name, rise, height)
    assert not rises[("torque", "s2.f_pinf")][2].resolved


# ------------------------------------------------------------------------------------------ wind rotor drive
def test_wind_rotor_drive_runs_with_a_tooth_fault():
    """Composition: the wind_4kw preset (a rotor in the wind) with a sun tooth crack runs a short record and
    lists the crack's lines."""
    from coupling.presets import get_preset
    from coupling.run import run_drivetrain
    params = dataclasses.replace(get_preset("wind_4kw"), faults=(ToothCrack("sun", 0, stiffness_loss=0.3),))
    result = run_drivetrain(params, RunProtocol(settle_time=0.05, record_time=0.2, resolution=5.0))
    assert "tip_speed_ratio" in result.metadata or "operating_point" in result.metadata
    assert ("torque", "f_sf") in {(l.signal, l.name) for l in result.lines}
    assert np.isfinite(result.series["T_em"]).all() and result.metadata["mean_torque_Nm"] < 0.0


def test_wind_rotor_drives_a_faulty_chain(grc):
    """The GRC chain behind a rotor sized for it (C_p,max 0.48 at λ 8.1 at the rated rotor speed gives 750 kW)
    in a constant wind just below that rating, with a stage-2 pinion crack: a short run generates."""
    from coupling.drives import DriveParameters
    from coupling.run import run_drivetrain
    from coupling.wind import WindParameters
    omega = 1878 * math.pi / 30 / 81.49  # rotor speed at the generator's rated speed [rad/s]
    radius = (750e3 / (0.48 * 0.5 * 1.225 * math.pi * (omega / 8.1) ** 3)) ** 0.2
    drive = DriveParameters(type="wind_rotor", radius=radius, rotor_inertia=1.0e6,
                            wind=WindParameters(kind="constant", mean_speed=0.97 * omega * radius / 8.1))
    params = dataclasses.replace(grc, drive=drive, faults=(_crack(),))
    result = run_drivetrain(params, RunProtocol(settle_time=0.02, record_time=0.2, resolution=5.0, current_order=2))
    assert -grc.generator.rated_torque < result.metadata["mean_torque_Nm"] < -0.5 * grc.generator.rated_torque
    names = {(l.signal, l.name) for l in result.lines}
    assert ("torque", "s2.f_pinf") in names
    # what a single stage's run has, the chain's has: the drive's 3P and its record, load sharing per planetary
    # stage (three equal planets: 1/3 each, factor 1), the kernels
    assert {("torque", "3P"), ("current", "fs-3P"), ("current", "fs+3P")} <= names
    three_p = {l.name: l for l in result.lines}["3P"].predicted_hz
    assert three_p == pytest.approx(3 * result.metadata["mean_speed_rpm"]["s1.input"] / 60 / drive.gear_ratio, rel=1e-9)
    assert {"tip_speed_ratio", "power_coefficient", "operating_point"} <= set(result.metadata)
    assert result.metadata["load_sharing"]["s1"] == pytest.approx([1 / 3] * 3, abs=1e-4)
    assert result.metadata["load_sharing_factor"]["s1"] == pytest.approx(1.0, abs=3e-4)
    assert result.metadata["solver_statistics"]["kernels"] != "none"
    # eq. (36) beyond first order, per planetary stage, named with the stage
    f_m = {l.name: l.predicted_hz for l in result.lines if l.signal == "torque"}["s1.f_m"]
    second = {l.name: l.predicted_hz for l in result.lines if l.signal == "current"}
    assert second["fs+2s1.f_m"] == pytest.approx(grc.grid.frequency + 2 * f_m, rel=1e-9)


def test_a_failed_chain_run_names_the_member_the_cause_and_the_remedy(grc):
    """The diagnosis of a single stage on a chain: RK44 above its stability limit stops with the time, the member
    (with its stage prefix), the gearbox's highest natural frequency (with the generator rotor) and the step it
    needs; a rectangular wave on stage 2 is refused before anything is built, naming that stage's key."""
    from coupling.run import RunDiverged, run_drivetrain
    from mbs_models.gearbox import chain_modes
    stiff = load_config(ROOT / "examples" / "two_planetary_one_parallel.toml")  # planet modes near 47 kHz
    with pytest.raises(RunDiverged) as caught:
        run_drivetrain(stiff, RunProtocol(settle_time=0.01, record_time=0.05, resolution=20.0, solver="rk44",
                                          step=4e-5, sample_rate=25000.0))
    error = caught.value
    f_max = max(chain_modes(stiff.gearbox, generator_inertia=stiff.generator.rotor_inertia).natural_frequencies_hz)
    assert 0.0 < error.time < 0.06
    assert f"{f_max:.0f} Hz" in error.cause and "RK44" in error.cause and "--step" in error.remedy
    assert error.member.startswith(("s1.", "s2.", "s3.", "generator", "the drive train"))
    rectangular = dataclasses.replace(grc, gearbox=dataclasses.replace(grc.gearbox, stages=(
        grc.gearbox.stages[0], dataclasses.replace(grc.gearbox.stages[1], mesh=dataclasses.replace(
            grc.gearbox.stages[1].mesh, waveform="rectangular")), grc.gearbox.stages[2])))
    with pytest.raises(ParameterError, match=r"gearbox\.stages\[1\]\.mesh\.waveform.*rectangular.*smoothed"):
        run_drivetrain(rectangular, RunProtocol(settle_time=0.01, record_time=0.05, resolution=20.0))
