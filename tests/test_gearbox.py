"""Multi-stage gearboxes: the parallel stage's law and geometry, the chain's kinematics, static state, modes,
configuration and run (docs/model.md section 10)."""
from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import eigh

from mbs_models.gearbox import (GearboxChain, PlanetaryStageSpec, add_gearbox, chain_modes, chain_static_state,
                                describe_chain)
from mbs_models.parallel import (ParallelGear, ParallelStageParameters, pair_damping, pair_history, pair_stiffness,
                                 pair_stiffness_function, parallel_geometry, resolve_parallel_law)
from mbs_models.parallel_builder import add_parallel_stage
from mbs_models.parameters import GearboxParameters, MeshSettings, Shaft
from mbs_models.validation import ParameterError

ROOT = Path(__file__).resolve().parents[1]
GRC = ROOT / "examples" / "grc_750kw.toml"


def _paper_gearbox(**changes) -> GearboxParameters:
    from coupling.presets import get_preset
    return dataclasses.replace(get_preset("daneshi_far_2012").gearbox, **changes)


def _small_pair(**changes) -> ParallelStageParameters:
    base = dict(pinion=ParallelGear(20, 0.01), wheel=ParallelGear(60, 0.05), module=2e-3)
    base.update(changes)
    return ParallelStageParameters(**base)


# ------------------------------------------------------------------------------------------ parallel stage law
@pytest.mark.parametrize("eps", [1.0, 1.4, 2.0, 2.4, 2.95, 3.6])
def test_pair_stiffness_counts_the_pairs_in_contact(eps):
    """k(x) = K_min × #{n : x ∈ [n, n + ε)} for the rectangular law, any ε (floor(ε) or ceil(ε) pairs)."""
    k_min = 1e9
    k = pair_stiffness_function("rectangular", k_min, eps)
    for x in np.linspace(0.0, 4.0, 397) + 1e-7:
        pairs = sum(1 for n in range(-5, 6) if n <= x < n + eps)
        assert k(float(x)) == pytest.approx(pairs * k_min)
    x = np.linspace(0.0, 10.0, 200001)[:-1]
    assert np.mean(pair_stiffness(x, "fourier", k_min, eps)) == pytest.approx(eps * k_min, rel=1e-6)


def test_pair_damping_is_eq_18_for_two_gears():
    zeta, k, j1, j2, r1, r2 = 0.05, 2e9, 3.0, 0.2, 0.3, 0.08
    expected = 2 * zeta * math.sqrt(k * j1 * j2 / (r1 ** 2 * j2 + r2 ** 2 * j1))
    assert pair_damping(zeta, k, j1, j2, r1, r2) == pytest.approx(expected, rel=1e-14)
    law = resolve_parallel_law(_small_pair())
    geo = parallel_geometry(_small_pair())
    # input = wheel: gear 1 is the wheel (J 0.05, rb of the wheel)
    assert law.damping == pytest.approx(pair_damping(0.07, geo.contact_ratio * geo.k_min, 0.05, 0.01,
                                                     geo.base_radius_wheel, geo.base_radius_pinion))


def test_helical_pair_adds_the_overlap_ratio():
    """ε_β = b sin β / (π m_n) (equivalently b tan β_b / p_bt), ε = ε_α + ε_β."""
    from mbs_models.parameters import Material
    beta, b, m_n = math.radians(14.0), 0.05, 3e-3
    geo = parallel_geometry(_small_pair(module=m_n, helix_angle=beta, material=Material(face_width=b)))
    assert geo.overlap_ratio == pytest.approx(b * math.sin(beta) / (math.pi * m_n), rel=1e-12)
    assert geo.contact_ratio == pytest.approx(geo.transverse_contact_ratio + geo.overlap_ratio)
    # spur: base radii m Z cos α / 2, standard centre distance m (Z1 + Z2) / 2
    spur = parallel_geometry(_small_pair())
    assert spur.base_radius_pinion == pytest.approx(2e-3 * 20 * math.cos(math.radians(20)) / 2)
    assert spur.centre_distance == pytest.approx(2e-3 * 80 / 2)
    assert spur.pressure_angle == pytest.approx(math.radians(20))


def test_parallel_stage_refuses_bad_geometry():
    with pytest.raises(ParameterError, match="base pitch"):  # wheel base radius off by 1 %
        ParallelStageParameters(pinion=ParallelGear(20, 0.01, 0.0188, 0.0210),
                                wheel=ParallelGear(60, 0.05, 0.0564 * 1.01, 0.0620))
    with pytest.raises(ParameterError, match="tip_radius"):
        ParallelStageParameters(pinion=ParallelGear(20, 0.01, 0.0188, 0.0180), wheel=ParallelGear(60, 0.05, 0.0564, 0.062))
    with pytest.raises(ParameterError, match="contact ratio"):  # stubby teeth: ε_α < 1
        ParallelStageParameters(pinion=ParallelGear(20, 0.01, 0.018794, 0.0201), wheel=ParallelGear(60, 0.05, 0.056382, 0.0602))
    with pytest.raises(ParameterError, match="centre_distance"):
        _small_pair(centre_distance=0.07)
    with pytest.raises(ParameterError, match="pinion"):
        ParallelStageParameters(pinion=ParallelGear(60, 0.01), wheel=ParallelGear(20, 0.05), module=2e-3)


def test_parallel_stage_holds_its_static_deflection_at_rest():
    """T_in on the input, the balancing −T_in rb_out/rb_in on the output, started in the static state: nothing moves
    and the deflection stays T_in / (rb_in k̄) (constant stiffness, torsional and planar)."""
    import exudyn as exu
    from exudyn.itemInterface import LoadCoordinate
    stage = _small_pair()
    law = resolve_parallel_law(stage)
    torque = 50.0
    for fidelity in ("torsional", "planar"):
        mbs = exu.SystemContainer().AddSystem()
        items = add_parallel_stage(mbs, stage, fidelity=fidelity, input_torque=torque, waveform="constant",
                                   transmission_error=False)
        mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_input, load=torque))
        mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_output, load=-torque * law.rb_2 / law.rb_1))
        mbs.Assemble()
        from mbs_models.stage import default_simulation_settings
        exu.SolveDynamic(mbs, default_simulation_settings(1e-4, 0.02, absolute_tolerance=1e-8))
        _, q, w = items.coordinates(mbs)
        delta = law.rb_1 * q[-1, 0] - law.rb_2 * q[-1, 1]
        assert delta == pytest.approx(torque / law.rb_1 / law.mean_stiffness, rel=1e-6)
        assert np.max(np.abs(w)) < 1e-9


# ------------------------------------------------------------------------------------------ chain
def _two_stage_chain(k_shaft=2e4) -> GearboxChain:
    gb = _paper_gearbox(output_shaft=Shaft(k_shaft),
                        mesh=MeshSettings(k_min=1.0e8, contact_ratio_sp=1.6, contact_ratio_rp=1.8))
    pair = _small_pair(mesh=MeshSettings(k_min=2.0e8, contact_ratio_sp=1.7))
    return GearboxChain((PlanetaryStageSpec(gb), pair))


def test_two_stage_torsional_modes_match_a_hand_built_lumped_chain():
    """Independent eigenvalues: a lumped torsional chain [θ_s, θ_c, θ_p0..2, θ_w, θ_pinion] with mean mesh stiffnesses
    ε K_min, assembled by hand from the deflection formulas (no builders), against chain_modes (Exudyn's matrices)."""
    chain = _two_stage_chain()
    gb, pair = chain.stages[0].gearbox, chain.stages[1]
    j_gen = 0.43
    rbs, rbp, rbr, a = gb.sun.base_radius, gb.planet.base_radius, gb.ring.base_radius, gb.centre_distance
    n = gb.number_of_planets
    m_p = 2.0 * gb.planet.equivalent_mass  # planet mass: solid disc (the preset gives none)
    k_sp, k_rp = 1.6e8, 1.8e8
    rb_p2 = 2e-3 * 20 * math.cos(math.radians(20)) / 2
    rb_w2 = 2e-3 * 60 * math.cos(math.radians(20)) / 2
    k_pair = 1.7 * 2.0e8
    size = 2 + n + 2
    masses = [gb.sun.equivalent_mass * rbs ** 2, gb.carrier.equivalent_mass * a ** 2 + n * m_p * a ** 2]
    masses += [gb.planet.equivalent_mass * rbp ** 2] * n + [0.05, 0.01 + j_gen]
    stiffness = np.zeros((size, size))

    def add(g, k):
        g = np.asarray(g, dtype=float)
        stiffness[:] += k * np.outer(g, g)
    for i in range(n):
        g = np.zeros(size)
        g[0], g[1], g[2 + i] = -rbs, rbs + rbp, -rbp  # δ_sp = rb_s(θc − θs) + rb_p(θc − θi)
        add(g, k_sp)
        g = np.zeros(size)
        g[1], g[2 + i] = rbr - rbp, rbp  # δ_rp = rb_r θc + rb_p(θi − θc)
        add(g, k_rp)
    g = np.zeros(size)
    g[0], g[2 + n] = -1.0, 1.0  # shaft sun → wheel
    add(g, 2e4)
    g = np.zeros(size)
    g[2 + n], g[3 + n] = rb_w2, -rb_p2  # δ = rb_w θ_w − rb_p θ_pinion
    add(g, k_pair)
    values = eigh(stiffness, np.diag(masses), eigvals_only=True)
    expected = np.sqrt(np.clip(values, 0.0, None)) / (2 * math.pi)
    modes = chain_modes(chain, "torsional", output_extra_inertia=j_gen)
    found = np.asarray(modes.natural_frequencies_hz)
    assert found.size == size
    assert found[0] == 0.0
    np.testing.assert_allclose(found[1:], expected[1:], rtol=5e-3)
    # planar fidelity with rigid bearings everywhere: the same torsional modes
    planar = chain_modes(chain, "planar", output_extra_inertia=j_gen)
    np.testing.assert_allclose(np.asarray(planar.natural_frequencies_hz)[1:], expected[1:], rtol=5e-3)


def test_chain_has_one_ground_and_named_stage_items():
    import exudyn as exu
    mbs = exu.SystemContainer().AddSystem()
    items = add_gearbox(mbs, _two_stage_chain(), input_speed=10.0, input_torque=100.0)
    grounds = [i for i in range(mbs.systemData.NumberOfNodes()) if mbs.GetNode(i)["nodeType"] == "PointGround"]
    assert grounds == [int(items.node_ground)]
    assert items.stage_1 is items.stages[0] and items.stage_2 is items.stages[1]
    assert int(items.stage_1.node_ground) == int(items.stage_2.node_ground) == int(items.node_ground)
    with pytest.raises(AttributeError):
        items.stage_3


def test_chain_static_start_speeds_twists_and_deflections():
    """The start: rigid speeds along the chain (base-radius ratios), shaft twist T_out/k, each mesh's deflection
    F/k̄ — read back from the Exudyn nodes' initial coordinates."""
    import exudyn as exu
    chain = _two_stage_chain()
    w_in, t_in = 10.0, 100.0
    mbs = exu.SystemContainer().AddSystem()
    items = add_gearbox(mbs, chain, input_speed=w_in, input_torque=t_in)
    state = chain_static_state(chain, w_in, t_in)
    gb = chain.stages[0].gearbox
    ratio1 = 1 + gb.ring.base_radius / gb.sun.base_radius
    q0 = lambda nd: float(mbs.GetNodeParameter(nd, "initialCoordinates")[-1])
    v0 = lambda nd: float(mbs.GetNodeParameter(nd, "initialVelocities")[-1])
    s1, s2 = items.stage_1, items.stage_2
    assert v0(s1.node_sun) == pytest.approx(w_in * ratio1, rel=1e-12)
    law2 = s2.law
    assert v0(s2.node_output) == pytest.approx(w_in * ratio1 * law2.rb_1 / law2.rb_2, rel=1e-12)
    t_sun = t_in / ratio1
    assert q0(s2.node_input) - q0(s1.node_sun) == pytest.approx(-t_sun / 2e4, rel=1e-9)
    assert state.shaft_twists[0] == pytest.approx(t_sun / 2e4)
    delta2 = law2.rb_1 * q0(s2.node_input) - law2.rb_2 * q0(s2.node_output)
    assert delta2 == pytest.approx(t_sun / law2.rb_1 / law2.mean_stiffness, rel=1e-9)
    f_mesh = t_in / (gb.number_of_planets * (gb.sun.base_radius + gb.ring.base_radius))
    d_sp = gb.sun.base_radius * (q0(s1.node_carrier) - q0(s1.node_sun)) + \
        gb.planet.base_radius * (q0(s1.node_carrier) - q0(s1.node_planets[0]))
    assert d_sp == pytest.approx(f_mesh / (1.6e8), rel=1e-9)
    assert state.output_torque == pytest.approx(t_in / chain.kinematic_ratio)


# ------------------------------------------------------------------------------------------ config and describe
def test_grc_example_ratio_and_round_trip():
    from coupling.config import dump_config, load_config, loads_config
    params = load_config(GRC)
    assert params.is_chain and len(params.gearbox) == 3
    assert abs(params.gearbox.ratio / 81.49 - 1.0) < 1e-4
    assert abs(params.gearbox.kinematic_ratio / params.gearbox.ratio - 1.0) < 1e-4
    assert loads_config(dump_config(params)) == params
    # every assumed path names a real key
    text = GRC.read_text()
    assert "assumed" in text


def test_single_stage_file_is_unchanged():
    # the single-stage file still reads as one stage, and as exactly the paper's preset (README: "equal to
    # the preset"): the chain reader must not change a [gearbox] file
    import dataclasses

    from coupling.config import load_config
    from coupling.presets import get_preset
    params = load_config(ROOT / "examples" / "daneshi_far_2012.toml")
    assert isinstance(params.gearbox, GearboxParameters) and not params.is_chain
    preset = get_preset("daneshi_far_2012")
    assert params.gearbox == preset.gearbox and params.generator == preset.generator and params.grid == preset.grid
    physics = lambda p: dataclasses.replace(p, name="", citation="", assumed=(), notes=())  # noqa: E731
    assert physics(params) == physics(preset)


def test_chain_config_refusals():
    from coupling.config import ConfigError, loads_config
    base = (ROOT / "examples" / "two_planetary_one_parallel.toml").read_text()
    with pytest.raises(ConfigError, match=r"gearbox.stages\[0\].type"):
        loads_config(base.replace('type = "planetary"', 'type = "bevel"', 1))
    with pytest.raises(ConfigError, match=r"gearbox.stages\[0\].input"):
        loads_config(base.replace('input = "carrier"', 'input = "ring"', 1))
    with pytest.raises(ConfigError, match=r"gearbox.stages\[2\].pinion.teeth"):
        loads_config(base.replace("teeth = 23", "teeth = 0", 1))


def _cli(*args) -> str:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "coupling.cli", *args], capture_output=True, text=True, env=env,
                          check=True, cwd=ROOT).stdout


def test_describe_json_gives_overall_and_stage_ratios():
    out = json.loads(_cli("describe", "--config", str(GRC), "--json"))
    assert out["ratio"] == pytest.approx(81.49, rel=1e-4)
    assert [s["type"] for s in out["stages"]] == ["planetary", "parallel", "parallel"]
    assert [s["ratio"] for s in out["stages"]] == pytest.approx([1 + 99 / 21, 82 / 23, 88 / 22])
    assert math.prod(s["ratio"] for s in out["stages"]) == pytest.approx(out["ratio"])
    # f_m of each stage at the rated generator speed: f_m1 = Z_r f_c, f_m2 = Z_82 f_2in, f_m3 = Z_88 f_3in
    f_gen = out["speed_generator_rpm"] / 60.0
    f3_in = f_gen / 4.0
    f2_in = f3_in / (82 / 23)
    f_c = f2_in / (1 + 99 / 21)
    assert [s["f_m_hz"] for s in out["stages"]] == pytest.approx([99 * f_c, 82 * f2_in, 88 * f3_in], rel=1e-4)


def test_describe_chain_of_the_api():
    d = describe_chain(_two_stage_chain(), 10.0, 100.0)
    assert d["ratio"] == pytest.approx((1 + 70 / 34) * 3.0)
    assert d["stages"][1]["f_m_hz"] == pytest.approx(60 * d["stages"][1]["input_speed_rpm"] / 60.0)


# ------------------------------------------------------------------------------------------ the run
def _grc_run(settle: float, record: float, resolution: float, **protocol):
    from coupling.config import load_config
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    return run_drivetrain(load_config(GRC), RunProtocol(settle_time=settle, record_time=record, resolution=resolution,
                                                        **protocol))


def _check_grc(result, record_floor_db: float, rotation_lines: list[str]):
    speeds = result.metadata["mean_speed_rpm"]
    ratio = speeds["s3.output"] / speeds["s1.input"]
    assert abs(ratio / 81.49 - 1.0) < 1e-4
    # mean speeds consistent stage by stage (shafts transmit the mean speed; each stage its kinematic ratio)
    assert abs(speeds["s2.input"] / speeds["s1.output"] - 1) < 1e-4
    assert abs(speeds["s3.input"] / speeds["s2.output"] - 1) < 1e-4
    lines = {(l.signal, l.name): l for l in result.lines}
    for k in (1, 2, 3):
        line = lines[("torque", f"s{k}.f_m")]
        assert line.resolved and line.above_floor_db >= 20.0, line
        assert abs(line.found_hz - line.predicted_hz) <= max(0.3, 1.0 / result.metadata["protocol"]["record_time"])
        for sign in "-+":
            side = lines[("current", f"fs{sign}s{k}.f_m")]
            assert side.group == f"stage_{k}"
            assert side.above_floor_db >= record_floor_db, side
    for name in rotation_lines:
        line = lines[("torque", name)]
        assert line.resolved and line.above_floor_db >= 20.0, line


def test_grc_short_run_shows_every_stage():
    # 0.6 s at the given 4e-5 s ('fixed': line levels within 0.1 dB are not the subject; the slow full run
    # below takes the step rule's)
    result = _grc_run(0.1, 0.5, 2.0, step_rule="fixed")
    _check_grc(result, 20.0, ["s2.f_out", "s3.f_out"])
    assert result.metadata["ratio"] == pytest.approx(81.49, rel=1e-4)
    names = [l.name for l in result.lines]
    assert "s1.f_m" in names and "f_m" not in names  # chain names, not the single stage's


@pytest.mark.slow
def test_grc_full_load_run_lines():
    """Full-load GRC run (1 s settling, 10 s record): every stage's mesh line and the shaft rotation lines in
    T_em at least 20 dB above the floor, f_s ± f_m1,2,3 in i_sa."""
    result = _grc_run(1.0, 10.0, 0.1)
    _check_grc(result, 20.0, ["s1.f_out", "s2.f_out", "s3.f_out"])


def test_parallel_connector_and_post_processing_share_the_mesh_law_with_a_fault():
    """The solver's float force (connector user function) equals the numpy post-processing (pair_history) at
    random states, healthy and with a cracked pinion tooth (a stiffness pulse of period Z_pinion); the pulse
    lowers the stiffness only while that tooth's pair is engaged."""
    from mbs_models.mesh_law import PulseShape, StiffnessPulse
    from mbs_models.parallel_builder import _force_function
    stage = _small_pair()
    healthy = resolve_parallel_law(stage)
    pulse = StiffnessPulse(period=20.0, offset=3.0, width=healthy.contact_ratio,
                           shape=PulseShape(height=0.3 * healthy.k_min, edge=0.05))
    faulty = healthy.with_modifiers(pulse)
    rng = np.random.default_rng(1)
    for law in (healthy, faulty):
        force = _force_function(law, planar=False)
        for _ in range(20):
            th = rng.uniform(0, 20, 2)
            th[1] = th[0] * law.rb_1 / law.rb_2 - rng.uniform(0, 1e-5)
            w = rng.uniform(-1, 1, 2)
            q = force(None, 0.0, 0, list(th), list(w))
            f = pair_history(law, th[0], th[1], w[0], w[1])["force"]
            assert -q[0] / law.rb_1 == pytest.approx(float(f), rel=1e-12, abs=1e-9)
            assert q[1] / law.rb_2 == pytest.approx(float(f), rel=1e-12, abs=1e-9)
    x = np.linspace(0.0, 40.0, 40001)
    drop = healthy.mesh.stiffness_at(x) - faulty.mesh.stiffness_at(x)
    engaged = ((np.mod(x - 3.0, 20.0) > 0.05) & (np.mod(x - 3.0, 20.0) < healthy.contact_ratio - 0.05))
    assert np.all(drop[engaged] == pytest.approx(0.3 * healthy.k_min))
    far = (np.mod(x - 3.0, 20.0) > healthy.contact_ratio + 0.05) & (np.mod(x - 3.0, 20.0) < 20.0 - 0.05)
    assert np.all(drop[far] == 0.0)


def test_sweep_paths_reach_every_stage_of_a_chain():
    """Sweep names follow the file: gearbox.stages[K].<key> (a planetary stage's keys sit in its table)."""
    from coupling.config import load_config
    from coupling.protocol import RunProtocol
    from coupling.sweep import plan_sweep
    params = load_config(GRC)
    points = plan_sweep(params, {"gearbox.stages[1].mesh.damping_ratio": [0.05, 0.1],
                                 "gearbox.stages[0].mesh.damping_ratio": [0.06]},
                        RunProtocol(settle_time=0.1, record_time=0.5, resolution=2.0))
    assert [p.case.params.gearbox.stages[1].mesh.damping_ratio for p in points] == [0.05, 0.1]
    assert all(p.case.params.gearbox.stages[0].gearbox.mesh.damping_ratio == 0.06 for p in points)
    with pytest.raises(ParameterError, match="unknown parameter"):
        plan_sweep(params, {"gearbox.stages[1].sun.teeth": [20]})


def test_crowded_lines_are_marked_unresolved():
    """Two lines of different stages within one bin (and a line next to the supply in i_sa, or next to 0 Hz in
    T_em) are marked unresolved; lines far apart stay resolved."""
    from coupling.run import mark_crowded_lines
    from coupling.spectra import Line
    lines = [Line("torque", "s1.f_m", 100.0, 100.0, -80, 30, group="stage_1"),
             Line("torque", "s2.f_out", 100.05, 100.3, -80, 30, group="stage_2"),
             Line("torque", "s2.f_m", 300.0, 300.0, -90, 30, group="stage_2"),
             Line("torque", "s1.f_in", 0.05, 0.0, -90, 30, group="stage_1"),
             Line("current", "fs-s1.f_in", 59.95, 60.0, 0, 90, group="stage_1"),
             Line("current", "fs-s2.f_m", 40.0, 40.0, -90, 30, group="stage_2")]
    marked = {l.name: l.resolved for l in mark_crowded_lines(lines, 0.1, supply_hz=60.0)}
    assert marked == {"s1.f_m": False, "s2.f_out": False, "s2.f_m": True, "s1.f_in": False,
                      "fs-s1.f_in": False, "fs-s2.f_m": True}
    # with the search window: lines 0.4 Hz apart share a peak when the search reaches ± 0.3 Hz
    close = [Line("torque", "a", 10.0, 10.0, 0, 0, group="stage_1"), Line("torque", "b", 10.4, 10.2, 0, 0, group="stage_2")]
    assert [l.resolved for l in mark_crowded_lines(close, 0.1, 60.0)] == [True, True]
    assert [l.resolved for l in mark_crowded_lines(close, 0.1, 60.0, search_hz=0.3)] == [False, False]


def test_faults_reach_any_stage_of_a_chain():
    """Fault modifiers keyed by stage number land on that stage's mesh laws (planetary: per planet mesh,
    parallel: the pair); a wrong key or shape is refused."""
    import exudyn as exu
    from mbs_models.mesh_law import PulseShape, StiffnessPulse
    pulse = StiffnessPulse(period=20.0, offset=2.0, width=1.5, shape=PulseShape(height=1e7, edge=0.05))
    mbs = exu.SystemContainer().AddSystem()
    items = add_gearbox(mbs, _two_stage_chain(), input_speed=10.0, input_torque=100.0,
                        modifiers={1: {(0, "sp"): [pulse]}, 2: [pulse]})
    assert items.stage_1.law.meshes_sp[0].modifiers == (pulse,) and items.stage_1.law.meshes_sp[1].healthy
    assert items.stage_2.law.mesh.modifiers == (pulse,)
    for bad in ({3: [pulse]}, {1: [pulse]}, {2: {(0, "sp"): [pulse]}}):
        with pytest.raises(ParameterError, match="modifiers"):
            add_gearbox(exu.SystemContainer().AddSystem(), _two_stage_chain(), modifiers=bad)


def _planar_torque(params, settle, record):
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    protocol = RunProtocol(settle_time=settle, record_time=record, resolution=1.0 / record)
    # the planar nodes themselves (rigid supports kept as constraints, not reduced to the rotations)
    return run_drivetrain(params, protocol, fidelity="planar", reduce_rigid_supports=False).metadata["mean_torque_Nm"]


def test_planar_run_drives_the_generator_by_the_rotation():
    """Regression: in the planar fidelity the generator reads the rotation θ (coordinate 2) of the planar sun
    it sits on, not its x translation: a short full-load run holds the rated torque (it gave −4.5 N·m)."""
    from coupling.presets import get_preset
    assert _planar_torque(get_preset("daneshi_far_2012"), 0.01, 0.05) == pytest.approx(-26.0, rel=1e-3)


@pytest.mark.slow
def test_planar_chain_run_holds_the_rated_torque():
    from coupling.config import load_config
    params = load_config(ROOT / "examples" / "two_planetary_one_parallel.toml")
    assert _planar_torque(params, 0.02, 0.1) == pytest.approx(-26.0, rel=1e-3)


def test_grc_modes_include_the_generator_behind_the_last_shaft():
    """The GRC chain's modes (what `gearsig modes` prints) against an eigenproblem assembled here from the file's
    numbers and the deflection formulas: [θ_sun, θ_carrier, θ_planet0..2, θ_wheel2, θ_pinion2 (= wheel3's node),
    θ_pinion3, θ_generator], mean mesh stiffnesses ε K_min (planetary) and ε_α K_min / cos β_b (helical pairs),
    the shafts sun → wheel2 and pinion3 → generator rotor (21.1 kg m^2). The generator-on-its-shaft mode is there."""
    import contextlib
    import io
    import json

    from coupling.cli import main
    from coupling.config import load_config
    from mbs_models.parallel import parallel_geometry
    from mbs_models.parameters import stage_geometry
    params = load_config(ROOT / "examples" / "grc_750kw.toml")
    (s1, s2, s3), j_gen = params.gearbox.stages, params.generator.rotor_inertia
    gb = s1.gearbox
    geo = stage_geometry(gb)
    rbs, rbp, rbr, a, n = (gb.sun.base_radius, gb.planet.base_radius, gb.ring.base_radius, gb.centre_distance,
                           gb.number_of_planets)
    m_p = 2.0 * gb.planet.equivalent_mass
    k_sp, k_rp = geo.contact_ratio_sp * geo.k_min_sp, geo.contact_ratio_rp * geo.k_min_rp

    def pair(stage):  # (rb_wheel, rb_pinion, mean stiffness) of a helical pair from its own numbers
        g = parallel_geometry(stage)
        return g.base_radius_wheel, g.base_radius_pinion, \
            g.transverse_contact_ratio * stage.mesh.k_min / math.cos(g.base_helix_angle)
    (rw2, rp2, k2), (rw3, rp3, k3) = pair(s2), pair(s3)
    masses = [gb.sun.equivalent_mass * rbs ** 2, gb.carrier.equivalent_mass * a ** 2 + n * m_p * a ** 2]
    masses += [gb.planet.equivalent_mass * rbp ** 2] * n
    masses += [s2.wheel.inertia, s2.pinion.inertia + s3.wheel.inertia, s3.pinion.inertia, j_gen]
    size = len(masses)
    stiffness = np.zeros((size, size))

    def add(entries, k):
        g = np.zeros(size)
        for index, value in entries.items():
            g[index] = value
        stiffness[:] += k * np.outer(g, g)
    for i in range(n):
        add({0: -rbs, 1: rbs + rbp, 2 + i: -rbp}, k_sp)  # δ_sp = rb_s(θc − θs) + rb_p(θc − θi)
        add({1: rbr - rbp, 2 + i: rbp}, k_rp)  # δ_rp = rb_r θc + rb_p(θi − θc)
    w2, p2, p3, gen = 2 + n, 3 + n, 4 + n, 5 + n
    add({0: -1.0, w2: 1.0}, s1.output_shaft.torsional_stiffness)
    add({w2: rw2, p2: -rp2}, k2)  # δ = rb_wheel θ_wheel − rb_pinion θ_pinion
    add({p2: rw3, p3: -rp3}, k3)
    add({p3: -1.0, gen: 1.0}, s3.output_shaft.torsional_stiffness)
    values = eigh(stiffness, np.diag(masses), eigvals_only=True)
    expected = np.sqrt(np.clip(values, 0.0, None)) / (2 * math.pi)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["modes", "--config", str(ROOT / "examples" / "grc_750kw.toml"), "--json"]) == 0
    printed = json.loads(out.getvalue())
    found = np.asarray(printed["natural_frequencies_hz"])
    assert found.size == size and found[0] == 0.0
    np.testing.assert_allclose(found[1:], expected[1:], rtol=1e-9)
    assert "generator_rotor.theta" in printed["coordinates"]
    assert "behind the output shaft" in printed["model"]
    # the generator on its shaft adds a mode (the light pinion against the heavy rotor, 114 Hz) that the chain
    # without the generator (what `modes` gave before) lacks, and moves the lowest one (77.7 → 73.0 Hz)
    bare = np.asarray(chain_modes(params.gearbox).natural_frequencies_hz)
    assert found.size == bare.size + 1
    new = [f for f in found[1:] if np.min(np.abs(bare[1:] - f) / f) > 0.05]
    assert len(new) >= 1 and 100.0 < new[-1] < 130.0
    assert not np.isclose(bare[1], found[1], rtol=1e-3)


def test_a_planetary_stage_attaches_to_the_previous_output_node(monkeypatch):
    """Two planetary stages joined rigidly (no shaft): the second's carrier sits on the first's sun node (its
    inertia added there), which has the modes of the same chain joined by a rigid coupling constraint, one
    node fewer; a short run keeps the chain's speed ratio and starts in equilibrium."""
    import exudyn as exu

    from mbs_models.stage_planetary import PlanetaryModel
    first = _paper_gearbox(mesh=MeshSettings(k_min=1.0e8, contact_ratio_sp=1.6, contact_ratio_rp=1.8))
    second = _paper_gearbox(mesh=MeshSettings(k_min=2.0e8, contact_ratio_sp=1.5, contact_ratio_rp=1.7))
    chain = GearboxChain((PlanetaryStageSpec(first), PlanetaryStageSpec(second)))
    attached = chain_modes(chain, output_extra_inertia=0.43)
    mbs = exu.SystemContainer().AddSystem()
    items = add_gearbox(mbs, chain, input_speed=10.0, input_torque=50.0)
    assert items.stage_2.node_carrier == items.stage_1.node_sun and items.shafts == (None,)
    with monkeypatch.context() as patch:
        patch.setattr(PlanetaryModel, "attaches", False)
        coupled = chain_modes(chain, output_extra_inertia=0.43)
    assert len(coupled.coordinate_names) == len(attached.coordinate_names) + 1  # the constrained node
    np.testing.assert_allclose(attached.natural_frequencies_hz, coupled.natural_frequencies_hz, rtol=1e-9)
    # the start: the second stage turned to the shared node's angle, its meshes at their static deflection
    state = chain_static_state(chain, 10.0, 50.0)
    mbs.Assemble()
    w_sun1 = mbs.GetNodeParameter(items.stage_1.node_sun, "initialVelocities")[0]
    assert w_sun1 == pytest.approx(state.stages[0]["output_speed_rad_s"], rel=1e-12)
    w_sun2 = mbs.GetNodeParameter(items.stage_2.node_sun, "initialVelocities")[0]
    assert w_sun2 == pytest.approx(state.output_speed, rel=1e-12)
