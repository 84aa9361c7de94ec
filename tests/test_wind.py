"""The wind drives it: the rotor drive, wind inputs, signatures under changing speed.

Independent calculations in the tests: the Heier C_p curve, the Kaimal PSD and the IEC gust are written
out here from their sources; the operating point and the linearised time constant are solved here from the
equivalent circuit (electrical.steady_state) and the rotor's own equations, not with coupling.drives.
Runs are short (constant mesh stiffness where the mesh is not the subject, a 2e-4 s step); the
turbulence acceptance (10 s record) is marked slow with a short default form.
"""
import contextlib
import dataclasses
import io
import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from coupling.cli import main
from coupling.config import ConfigError, dump_config, loads_config
from coupling.drives import (ConstantTorqueDrive, DriveParameters, WindRotorDrive, drive_from_parameters,
                             heier_power_coefficient)
from coupling.presets import get_preset
from coupling.protocol import RunProtocol
from coupling.run import run_drivetrain
from coupling.spectra import amplitude_spectrum, find_line, order_spectrum
from coupling.sweep import plan_sweep
from coupling import wind as wind_module
from coupling.wind import WindParameters, build_wind, extreme_operating_gust, kaimal_series
from electrical.grid import phase_voltages
from electrical.steady_state import steady_state_at_speed
from mbs_models.parameters import stage_inertia
from mbs_models.validation import ParameterError

WIND = get_preset("wind_4kw")
FAST = dict(step=2e-4, sample_rate=5000.0, stiffness="constant", step_rule="fixed")  # the mesh is not the subject here


def cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def with_wind(params, **changes):
    drive = params.drive
    extra = {k: changes.pop(k) for k in list(changes) if k in {f.name for f in dataclasses.fields(DriveParameters)}}
    return dataclasses.replace(params, drive=dataclasses.replace(drive, wind=dataclasses.replace(drive.wind, **changes),
                                                                 **extra))


# ------------------------------------------------------------------ the rotor's physics, written out here
HEIER = (0.5176, 116.0, 0.4, 5.0, 21.0, 0.0068)


def cp_heier(lam, beta=0.0):
    """Heier (1998) / MathWorks: c1 (c2/λi − c3 β − c4) e^(−c5/λi) + c6 λ, 1/λi = 1/(λ+0.08β) − 0.035/(β³+1)."""
    c1, c2, c3, c4, c5, c6 = HEIER
    inv = 1.0 / (lam + 0.08 * beta) - 0.035 / (beta ** 3 + 1.0)
    return c1 * (c2 * inv - c3 * beta - c4) * math.exp(-c5 * inv) + c6 * lam


def ratios(params):
    gb = params.gearbox
    to_sun = 1.0 + gb.ring.base_radius / gb.sun.base_radius            # ω_s / ω_c
    planet = 1.0 - gb.ring.base_radius / gb.planet.base_radius          # ω_p / ω_c
    return to_sun, planet


def rotor_side(params):
    """Aerodynamic torque T(Ω, v) and generator torque reflected to the rotor shaft T_g(Ω) [N·m]."""
    d = params.drive
    to_sun, _ = ratios(params)
    k = to_sun * d.gear_ratio    # generator speed / rotor speed

    def aero(w, v):
        return 0.5 * d.air_density * math.pi * d.radius ** 2 * v ** 3 * cp_heier(w * d.radius / v) / w

    def generator(w):
        return -steady_state_at_speed(params.generator, params.grid, w * k).torque * k

    return aero, generator, k


def operating_speed(params, v):
    aero, generator, _ = rotor_side(params)
    return brentq(lambda w: aero(w, v) - generator(w), 20.0, 60.0, xtol=1e-12)


def inertia_at_rotor(params):
    """J_rotor + g² (J_c + N M_p a² + (J_s + J_gen)(ω_s/ω_c)² + N J_p (ω_p/ω_c)²) [kg·m²]."""
    gb, d = params.gearbox, params.drive
    si = stage_inertia(gb, 0.0)
    to_sun, planet = ratios(params)
    n = len(gb.planet_angles)
    carrier = (si.inertia_carrier + n * si.mass_planet * gb.centre_distance ** 2
               + (si.inertia_sun + params.generator.rotor_inertia) * to_sun ** 2 + n * si.inertia_planet * planet ** 2)
    return d.rotor_inertia + d.gear_ratio ** 2 * carrier


def test_heier_curve_has_its_published_optimum():
    lam = np.linspace(2.0, 14.0, 12001)
    cp = heier_power_coefficient(lam, 0.0)
    mine = np.array([cp_heier(x) for x in lam])
    assert np.allclose(cp, mine, rtol=1e-12, atol=1e-15)
    # MathWorks' Wind Turbine block: C_p,max = 0.48 at λ = 8.1 for β = 0
    assert cp.max() == pytest.approx(0.48, abs=0.001)
    assert lam[np.argmax(cp)] == pytest.approx(8.1, abs=0.05)
    assert heier_power_coefficient(8.1, 10.0) < 0.48 - 0.1  # pitching sheds power


def test_wind_4kw_is_rated_at_its_rated_wind_near_the_optimum():
    v = WIND.drive.wind.mean_speed
    w = operating_speed(WIND, v)
    aero, generator, k = rotor_side(WIND)
    assert generator(w) / k == pytest.approx(WIND.generator.rated_torque, rel=5e-4)  # sun torque = 26 N·m
    assert w * WIND.drive.radius / v == pytest.approx(8.1, rel=0.01)
    point = drive_from_parameters(WIND, 1.0, 1.0).operating_point(WIND)
    assert point.rotor_speed == pytest.approx(w, rel=1e-9)
    assert point.generator.torque == pytest.approx(-WIND.generator.rated_torque, rel=5e-4)
    assert point.carrier_torque * point.carrier_speed == pytest.approx(aero(w, v) * w, rel=1e-9)  # ideal gear


def test_constant_torque_drive_keeps_its_operating_point():
    from coupling.drivetrain import ConstantTorqueDrive as Old
    from electrical.steady_state import speed_for_torque, synchronous_speed, torque_speed_curve
    paper = get_preset("daneshi_far_2012")
    drive = Old(torque=79.5)
    point = drive.operating_point(paper)
    to_sun, _ = ratios(paper)
    # the generator runs where the equivalent circuit's torque balances the drive through the gear, checked
    # on the torque-speed curve itself (not by the inversion speed_for_torque the drive uses)
    curve = torque_speed_curve(paper.generator, paper.grid, np.array([point.generator.speed]))
    assert float(curve["torque"][0]) == pytest.approx(-79.5 / to_sun, rel=1e-6)
    assert point.generator.speed > synchronous_speed(paper.generator, paper.grid)  # generating
    assert point.generator.speed == pytest.approx(speed_for_torque(paper.generator, paper.grid, 79.5 / to_sun).speed)
    assert point.carrier_speed == pytest.approx(point.generator.speed / to_sun)
    assert drive.torque(1.0, 2.0, 3.0) == 79.5 and drive.mean_torque(0.0) == 79.5 and drive.lines({"carrier": 50}) == []
    assert isinstance(drive_from_parameters(paper, 0.5), ConstantTorqueDrive)
    given = dataclasses.replace(paper, drive=DriveParameters(type="constant_torque", torque=60.0))
    assert drive_from_parameters(given, 1.0) == ConstantTorqueDrive(60.0)
    with pytest.raises(ParameterError) as error:
        drive_from_parameters(given, 0.5)
    assert error.value.path == "load"


def test_rotor_declares_3p_from_the_rotor_speed():
    drive = WindRotorDrive(WIND.drive, 1.0)
    (line,) = drive.lines({"carrier": 50.0, "sun": 150.0})
    assert line.name == "3P" and line.sidebands
    assert line.frequency_hz == pytest.approx(3.0 * 50.0 / WIND.drive.gear_ratio / (2 * math.pi))


# ------------------------------------------------------------------ wind inputs
def kaimal(f, sigma, v, z):
    """IEC 61400-1 ed. 3 (C.2): S = 4 σ² (L/V) / (1 + 6 f L/V)^(5/3), L = 8.1 Λ1, Λ1 = 0.7 z below 60 m."""
    length = 8.1 * (0.7 * z if z < 60.0 else 42.0)
    return 4.0 * sigma ** 2 * (length / v) / (1.0 + 6.0 * f * length / v) ** (5.0 / 3.0)


def test_numpy_kaimal_record_has_the_spectrum_and_reproduces():
    v, ti, z, dt, duration = 10.0, 0.12, 18.0, 0.05, 1800.0
    t, u = kaimal_series(duration, dt, v, ti, z, seed=3)
    assert u.mean() == pytest.approx(v, rel=1e-12) and u.std() == pytest.approx(ti * v, rel=1e-12)
    assert np.array_equal(kaimal_series(duration, dt, v, ti, z, seed=3)[1], u)
    assert not np.allclose(kaimal_series(duration, dt, v, ti, z, seed=4)[1], u)
    # band powers of the record against the integral of the PSD (scaled as the record: variance σ²)
    f = np.fft.rfftfreq(u.size, dt)
    power = 2.0 * np.abs(np.fft.rfft(u - u.mean())) ** 2 / u.size ** 2
    psd = kaimal(f[1:], ti * v, v, z)
    psd *= (ti * v) ** 2 / np.sum(psd * (f[1] - f[0]))
    for low, high in ((0.005, 0.05), (0.05, 0.5), (0.5, 5.0)):
        band = (f[1:] >= low) & (f[1:] < high)
        assert np.sum(power[1:][band]) == pytest.approx(np.sum(psd[band]) * (f[1] - f[0]), rel=0.25)


def test_pyconturb_draws_the_same_statistics():
    pytest.importorskip("pyconturb")
    wind = WindParameters(kind="turbulent", mean_speed=10.0, turbulence_intensity=0.12, seed=5, generator="pyconturb")
    first = build_wind(wind, 20.0)
    assert first.description["generator"] == "pyconturb"
    assert first.values.mean() == pytest.approx(10.0, rel=1e-9) and first.values.std(ddof=1) == pytest.approx(1.2, rel=1e-6)
    assert np.array_equal(build_wind(wind, 20.0).values, first.values)


def test_extreme_operating_gust_shape():
    v, gust, period, start = 10.0, 4.0, 10.5, 2.0
    t = np.array([0.0, start, start + period / 2, start + period, start + period + 1.0])
    expected = [v, v, v + 0.74 * gust, v, v]  # sin(3π/2)(1 − cos π) = −2 at the middle
    assert np.allclose(extreme_operating_gust(t, v, gust, start), expected, atol=1e-12)
    tau = np.linspace(0, period, 2001)
    shape = v - 0.37 * gust * np.sin(3 * np.pi * tau / period) * (1 - np.cos(2 * np.pi * tau / period))
    assert np.allclose(extreme_operating_gust(start + tau, v, gust, start), shape)
    built = build_wind(WindParameters(kind="gust", mean_speed=v, gust_amplitude=gust, step_time=start), 14.0)
    assert built.speed(start + period / 2) == pytest.approx(v + 0.74 * gust, abs=1e-9)


def test_step_and_file_inputs(tmp_path):
    step = build_wind(WindParameters(kind="step", mean_speed=8.0, step_size=1.5, step_time=0.5), 2.0)
    assert step.speed(0.499) == 8.0 and step.speed(0.5) == 9.5 and step.speed(1.9) == 9.5
    path = tmp_path / "wind.csv"
    path.write_text("time_s,speed_mps\n0,8\n1,10\n3,10\n")
    built = build_wind(WindParameters(kind="file", file=str(path)), 2.0)
    assert built.speed(0.25) == pytest.approx(8.5) and built.speed(1.5) == pytest.approx(10.0)
    with pytest.raises(ParameterError, match="must cover the whole run"):
        build_wind(WindParameters(kind="file", file=str(path)), 5.0)
    path.write_text("0,8\n1,-2\n")
    with pytest.raises(ParameterError) as error:
        build_wind(WindParameters(kind="file", file=str(path)), 0.5)
    assert "-2 m/s" in str(error.value.value) and ">= 0 m/s" in error.value.rule


# ------------------------------------------------------------------ configuration, CLI, bad input
def test_drive_table_reads_with_units_and_round_trips():
    again = loads_config(dump_config(WIND))
    assert again.drive == WIND.drive
    text = dump_config(get_preset("daneshi_far_2012")) + (
        '\n[drive]\ntype = "wind_rotor"\nradius = "2150 mm"\nair_density = "1.2 kg/m^3"\nrotor_inertia = 20.0\n'
        'gear_ratio = 1.4\n\n[drive.wind]\nkind = "turbulent"\nmean_speed = "36 km/h"\nturbulence_intensity = 0.1\nseed = 2\n')
    params = loads_config(text)
    assert params.drive.radius == pytest.approx(2.15) and params.drive.air_density == pytest.approx(1.2)
    assert params.drive.wind.mean_speed == pytest.approx(10.0) and params.drive.wind.seed == 2


def test_negative_wind_is_refused_with_key_value_and_rule():
    text = dump_config(WIND).replace("mean_speed = 9.994  # m/s", "mean_speed = -3.0  # m/s")
    with pytest.raises(ConfigError) as error:
        loads_config(text)
    assert error.value.path == "drive.wind.mean_speed" and error.value.value == "-3 m/s"
    assert ">= 0 m/s" in error.value.rule
    code, _, err = cli(["run", "--preset", "wind_4kw", "--wind", "-3", "--quiet", "--out", "/tmp/never_written"])
    assert code == 2 and "--wind" in err and "-3 m/s" in err


def test_cp_table_not_a_function_of_lambda_is_refused(tmp_path):
    path = tmp_path / "cp.csv"
    path.write_text("lambda,beta_deg,cp\n2,0,0.1\n6,0,0.40\n6,0,0.45\n10,0,0.3\n")
    params = with_wind(WIND, power_coefficient="table", cp_table=str(path))
    with pytest.raises(ParameterError) as error:
        drive_from_parameters(params, 1.0, 1.0)
    assert error.value.path == "drive.cp_table" and "λ = 6 at β = 0 deg" in error.value.value
    assert "function of λ" in error.value.rule


def test_tip_speed_ratio_outside_the_table_is_refused(tmp_path):
    path = tmp_path / "cp.csv"
    lam = np.arange(2.0, 7.01, 0.5)  # the operating λ is 8.1: beyond the table
    path.write_text("".join(f"{x},0,{cp_heier(x)}\n" for x in lam))
    params = with_wind(WIND, power_coefficient="table", cp_table=str(path))
    drive = drive_from_parameters(params, 1.0, 1.0)
    with pytest.raises(ParameterError) as error:
        drive.operating_point(params)
    assert error.value.path == "drive.cp_table" and error.value.value.startswith("λ = 8.")
    assert "outside the table (2 to 7)" in error.value.rule
    # within its range the table gives the curve it tabulates
    wide = tmp_path / "wide.csv"
    wide.write_text("".join(f"{x},0,{cp_heier(x)}\n" for x in np.arange(2.0, 14.01, 0.05)))
    table = with_wind(WIND, power_coefficient="table", cp_table=str(wide))
    assert drive_from_parameters(table, 1.0, 1.0).operating_point(table).rotor_speed == \
        pytest.approx(operating_speed(WIND, WIND.drive.wind.mean_speed), rel=1e-4)


def test_sweep_over_wind_speed_and_turbulence_needs_a_seed():
    points = plan_sweep(WIND, ["wind.mean_speed=6:12:1"])
    assert [p.case.params.drive.wind.mean_speed for p in points] == [6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0]
    turbulent = with_wind(WIND, kind="turbulent", turbulence_intensity=0.12)
    with pytest.raises(ParameterError) as error:
        plan_sweep(turbulent, ["wind.mean_speed=6:12:1"])
    assert error.value.path == "drive.wind.seed" and "not reproducible" in error.value.rule
    seeded = plan_sweep(with_wind(turbulent, seed=1), ["wind.mean_speed=6:12:1"])
    assert len(seeded) == 7
    code, _, err = cli(["sweep", "--preset", "wind_4kw", "--vary", "wind.mean_speed=6:12:1", "--turbulence", "0.12",
                        "--dry-run"])
    assert code == 2 and "drive.wind.seed" in err


def test_wind_options_need_a_rotor():
    code, _, err = cli(["run", "--wind", "11", "--quiet", "--out", "/tmp/never_written"])
    assert code == 2 and "wind-rotor drive" in err


# ------------------------------------------------------------------ runs
@pytest.fixture(scope="module")
def steady_run():
    protocol = RunProtocol(settle_time=0.2, record_time=1.0, resolution=1.0, **FAST)
    return run_drivetrain(WIND, protocol)


def test_steady_wind_runs_at_the_operating_point(steady_run):
    md = steady_run.metadata
    assert md["mean_torque_Nm"] == pytest.approx(-WIND.generator.rated_torque, rel=0.01)
    w = operating_speed(WIND, WIND.drive.wind.mean_speed)
    assert md["mean_rotor_speed_rpm"] == pytest.approx(w * 30 / math.pi, rel=1e-3)
    assert md["mean_speed_rpm"]["carrier"] == pytest.approx(w * WIND.drive.gear_ratio * 30 / math.pi, rel=1e-3)
    assert md["mean_wind_mps"] == pytest.approx(WIND.drive.wind.mean_speed)
    assert md["tip_speed_ratio"] == pytest.approx(w * WIND.drive.radius / WIND.drive.wind.mean_speed, rel=1e-3)
    assert md["power_coefficient"] == pytest.approx(cp_heier(md["tip_speed_ratio"]), rel=1e-6)


def test_steady_wind_power_balance(steady_run):
    """Rotor power = electrical power + copper and mesh losses + d(kinetic energy)/dt, over the record."""
    s, gen, gb = steady_run.series, WIND.generator, WIND.gearbox
    t = steady_run.time
    dt = t[1] - t[0]
    rotor_power = np.mean(s["T_drive"] * s["omega_carrier"])   # ideal extra gear: rotor power reaches the carrier
    v = phase_voltages(WIND.grid, t)
    i_s = np.column_stack([s["i_sa"], s["i_sb"], s["i_sc"]])
    i_r = np.column_stack([s["i_ra"], s["i_rb"], s["i_rc"]])
    electrical = -np.mean(np.sum(v * i_s, axis=1))  # into the grid
    copper = np.mean(gen.stator_resistance * np.sum(i_s ** 2, axis=1) + gen.rotor_resistance * np.sum(i_r ** 2, axis=1))
    si = stage_inertia(gb, 0.0)
    n = len(gb.planet_angles)
    mesh = sum(np.mean(d * np.gradient(s[f"delta_{m}{i}"], dt) ** 2)
               for m, d in (("sp", si.damping_sp), ("rp", si.damping_rp)) for i in range(n))
    j_carrier = si.inertia_carrier + n * si.mass_planet * gb.centre_distance ** 2 + WIND.drive.rotor_inertia / WIND.drive.gear_ratio ** 2
    energy = 0.5 * ((si.inertia_sun + gen.rotor_inertia) * s["omega_sun"] ** 2 + j_carrier * s["omega_carrier"] ** 2
                    + si.inertia_planet * sum(s[f"omega_planet{i}"] ** 2 for i in range(n)))
    kinetic = (energy[-1] - energy[0]) / (t[-1] - t[0])
    assert rotor_power == pytest.approx(electrical + copper + mesh + kinetic, rel=0.01)
    assert rotor_power == pytest.approx(gen.rated_torque * steady_run.metadata["mean_speed_rpm"]["sun"] * math.pi / 30,
                                        rel=0.01)


def test_3p_ripple_stands_in_torque_and_current(steady_run):
    lines = {(l.signal, l.name): l for l in steady_run.lines}
    for key in (("torque", "3P"), ("current", "fs-3P"), ("current", "fs+3P")):
        assert lines[key].above_floor_db >= 20.0, key
        assert lines[key].group == "rotor"
    rotor_hz = steady_run.metadata["mean_rotor_speed_rpm"] / 60.0
    assert lines[("torque", "3P")].found_hz == pytest.approx(3 * rotor_hz, abs=1.0)
    # the ripple a T_c on the carrier, through the gear ratio to the sun, is an upper bound of the T_em line:
    # the inertias between filter it
    to_sun, _ = ratios(WIND)
    bound = WIND.drive.ripple_3p * steady_run.metadata["start"]["carrier_torque_Nm"] / to_sun
    assert lines[("torque", "3P")].level_db < 20 * math.log10(bound / WIND.generator.rated_torque)


def test_wind_step_settles_with_the_linearised_time_constant():
    """+1 m/s at 0.2 s: the approach to the new operating point decays as exp(−t/τ) with
    τ = J_total / (−∂(T_rotor − T_gen,reflected)/∂Ω) at the new point, all at the rotor shaft."""
    v0, step_time = WIND.drive.wind.mean_speed, 0.2
    params = with_wind(WIND, kind="step", step_size=1.0, step_time=step_time, ripple_3p=0.0)
    result = run_drivetrain(params, RunProtocol(settle_time=0.1, record_time=2.0, resolution=0.5, **FAST))
    aero, generator, _ = rotor_side(WIND)
    v1 = v0 + 1.0
    w1 = operating_speed(WIND, v1)
    h = 1e-4
    slope = (aero(w1 + h, v1) - generator(w1 + h) - aero(w1 - h, v1) + generator(w1 - h)) / (2 * h)
    tau = inertia_at_rotor(WIND) / -slope
    t = result.time
    rotor = result.series["omega_carrier"] / WIND.drive.gear_ratio
    assert rotor[0] == pytest.approx(operating_speed(WIND, v0), rel=1e-3)
    error = w1 - rotor
    start = error[np.argmin(np.abs(t - step_time))]
    tail = (error < 0.35 * start) & (error > 0.05 * start) & (t > step_time)  # the approach to the new point
    measured = -1.0 / np.polyfit(t[tail], np.log(error[tail]), 1)[0]
    assert measured == pytest.approx(tau, rel=0.10)


def turbulent_run(record, seed=1, settle=0.2):
    params = with_wind(WIND, kind="turbulent", turbulence_intensity=0.12, seed=seed, generator="numpy")
    return run_drivetrain(params, RunProtocol(settle_time=settle, record_time=record, resolution=1.0 / record))


def order_and_fft_heights(result):
    """Height of the mesh line above its local floor: in the order spectrum (order Z_r, floor ±5 orders outside
    ±0.5) and in the plain FFT (f_m at the mean speed, the same band in Hz)."""
    z = WIND.gearbox.ring.teeth
    fc = result.metadata["mean_speed_rpm"]["carrier"] / 60.0
    orders = order_spectrum(result.series["T_em"], result.series["theta_carrier"], reference=26.0)
    _, level_o, height_o = find_line(orders, float(z), search_hz=0.05, floor_band_hz=5.0, exclude_hz=0.5)
    fft = amplitude_spectrum(result.series["T_em"], result.sample_rate, reference=26.0)
    _, level_f, height_f = find_line(fft, z * fc, search_hz=0.3, floor_band_hz=5.0 * fc, exclude_hz=0.5 * fc)
    return level_o, height_o, level_f, height_f


def test_turbulent_wind_order_spectrum_short():
    result = turbulent_run(0.3, settle=0.1)
    assert result.metadata["speed_spread_percent"] > 0.0
    level_o, height_o, level_f, height_f = order_and_fft_heights(result)
    assert height_o >= 20.0
    assert level_o >= level_f - 1.0


@pytest.mark.slow
def test_turbulent_wind_order_spectrum_10s():
    """TI 12 %, 10 s: the mesh order Z_r stands >= 20 dB above its local floor in the order spectrum, and the
    plain FFT's line is smeared (lower and less above its floor). Numbers in the README, section Wind."""
    result = turbulent_run(10.0)
    level_o, height_o, level_f, height_f = order_and_fft_heights(result)
    print(f"speed spread {result.metadata['speed_spread_percent']:.3f} %; order: {level_o:.1f} dB, {height_o:.1f} dB "
          f"above floor; FFT: {level_f:.1f} dB, {height_f:.1f} dB above floor")
    assert height_o >= 20.0
    assert level_o > level_f + 3.0 and height_o > height_f + 3.0


def test_run_json_carries_the_wind_keys(tmp_path):
    code, out, err = cli(["run", "--preset", "wind_4kw", "--wind", "9", "--settle", "0.1", "--record", "0.2",
                          "--resolution", "5", "--step", "2e-4", "--sample-rate", "5000", "--stiffness", "constant",
                          "--json", "--quiet", "--out", str(tmp_path)])
    assert code == 0, err
    summary = json.loads(out)
    for key in ("mean_wind_mps", "mean_rotor_speed_rpm", "tip_speed_ratio", "power_coefficient", "speed_spread_percent"):
        assert math.isfinite(summary[key]), key
    assert summary["mean_wind_mps"] == pytest.approx(9.0)
    w = operating_speed(WIND, 9.0)
    assert summary["mean_rotor_speed_rpm"] == pytest.approx(w * 30 / math.pi, rel=1e-3)
    names = {(l["signal"], l["name"]) for l in summary["lines"]}
    assert {("torque", "3P"), ("current", "fs-3P"), ("current", "fs+3P")} <= names
    assert (tmp_path / "order_spectrum.png").exists() and (tmp_path / "spectrogram.png").exists()


def test_low_speed_shaft_keeps_the_operating_point():
    from mbs_models.parameters import Shaft
    shaft = Shaft(torsional_stiffness=2e4, torsional_damping=20.0, inertia=1.0)
    params = with_wind(WIND, shaft=shaft)
    result = run_drivetrain(params, RunProtocol(settle_time=0.2, record_time=0.5, resolution=2.0, **FAST))
    w = operating_speed(WIND, WIND.drive.wind.mean_speed)  # a shaft changes no steady state
    assert result.metadata["mean_rotor_speed_rpm"] == pytest.approx(w * 30 / math.pi, rel=1e-3)
    assert result.metadata["mean_torque_Nm"] == pytest.approx(-WIND.generator.rated_torque, rel=0.01)
    # the hub's power reaches the grid through the shaft: P_hub = P_el + copper + shaft damping + dE/dt
    s, t, g2 = result.series, result.time, WIND.drive.gear_ratio ** 2
    v = phase_voltages(WIND.grid, t)
    i_s = np.column_stack([s["i_sa"], s["i_sb"], s["i_sc"]])
    i_r = np.column_stack([s["i_ra"], s["i_rb"], s["i_rc"]])
    gen, gb = WIND.generator, WIND.gearbox
    electrical = -np.mean(np.sum(v * i_s, axis=1))
    copper = np.mean(gen.stator_resistance * np.sum(i_s ** 2, axis=1) + gen.rotor_resistance * np.sum(i_r ** 2, axis=1))
    damping = np.mean(shaft.torsional_damping / g2 * (s["omega_hub"] - s["omega_carrier"]) ** 2)
    si, n = stage_inertia(gb, 0.0), len(gb.planet_angles)
    j_hub = (WIND.drive.rotor_inertia + 0.5 * shaft.inertia) / g2  # 'ends': half the shaft on each end
    j_carrier = si.inertia_carrier + n * si.mass_planet * gb.centre_distance ** 2 + 0.5 * shaft.inertia / g2
    energy = 0.5 * ((si.inertia_sun + gen.rotor_inertia) * s["omega_sun"] ** 2 + j_carrier * s["omega_carrier"] ** 2
                    + si.inertia_planet * sum(s[f"omega_planet{i}"] ** 2 for i in range(n))
                    + j_hub * s["omega_hub"] ** 2)
    twist = s["theta_hub"] - s["theta_carrier"]
    # the shaft carries the carrier torque: mean twist T_c / (k/g²)
    assert np.mean(twist) == pytest.approx(result.metadata["start"]["carrier_torque_Nm"] * g2 / shaft.torsional_stiffness,
                                           rel=0.01)
    energy += 0.5 * shaft.torsional_stiffness / g2 * twist ** 2
    hub_power = np.mean(s["T_drive"] * s["omega_hub"])
    kinetic = (energy[-1] - energy[0]) / (t[-1] - t[0])
    assert hub_power == pytest.approx(electrical + copper + damping + kinetic, rel=0.01)
    # a planar stage whose members translate has no carrier Node1D for the hub (this stage's supports are
    # rigid: a planar run of it carries the rotations alone, mbs_models.planar.planar_model, and runs)
    with pytest.raises(ParameterError, match="torsional fidelity"):
        run_drivetrain(WIND, RunProtocol(settle_time=0.0, record_time=0.1, resolution=10.0, **FAST), fidelity="planar",
                       reduce_rigid_supports=False)


def test_wind_options_build_the_wind(tmp_path):
    import argparse
    from coupling.commands.common import apply_wind_options
    path = tmp_path / "w.csv"
    path.write_text("0,9\n100,9\n")
    ns = argparse.Namespace(wind=None, wind_file=str(path), turbulence=None, seed=None)
    assert apply_wind_options(WIND, ns).drive.wind.kind == "file"
    ns = argparse.Namespace(wind=11.0, wind_file=None, turbulence=0.12, seed=1)
    wind = apply_wind_options(WIND, ns).drive.wind
    assert (wind.kind, wind.mean_speed, wind.turbulence_intensity, wind.seed) == ("turbulent", 11.0, 0.12, 1)
    with pytest.raises(ParameterError) as error:
        apply_wind_options(WIND, argparse.Namespace(wind=None, wind_file=None, turbulence=1.5, seed=None))
    assert error.value.path == "--turbulence"
    with pytest.raises(ParameterError, match="not with --wind"):
        apply_wind_options(WIND, argparse.Namespace(wind=9.0, wind_file=str(path), turbulence=None, seed=None))


# ------------------------------------------------------------------ spectra under changing speed (plain numpy)
def test_order_spectrum_keeps_an_angle_locked_line_sharp():
    """x = A cos(Z θ) with a carrier speed wandering ±3 %: one line of amplitude A at order Z in the order
    spectrum; the plain FFT spreads it (its peak well below A)."""
    fs, duration, z, amplitude = 5000.0, 10.0, 70, 0.5
    t = np.arange(int(fs * duration)) / fs
    speed = 2 * np.pi * 8.5 * (1.0 + 0.03 * np.sin(2 * np.pi * 0.37 * t))
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) / fs)])
    x = amplitude * np.cos(z * theta)
    orders = order_spectrum(x, theta)
    k = np.argmax(orders.amplitude)
    assert orders.frequency[k] == pytest.approx(z, abs=orders.resolution)
    assert orders.amplitude[k] == pytest.approx(amplitude, rel=0.16)  # Hann scalloping at most 1.4 dB
    fft = amplitude_spectrum(x, fs)
    assert fft.amplitude.max() < 0.3 * amplitude
    with pytest.raises(ParameterError, match="strictly"):
        order_spectrum(x, theta[::-1])


def test_spectrogram_reads_amplitudes_and_tracks_follow_the_speed():
    from coupling.spectra import line_tracks, spectrogram
    from mbs_models.kinematics import characteristic_frequencies
    fs = 2000.0
    t = np.arange(int(fs * 4.0)) / fs
    x = 2.0 * np.cos(2 * np.pi * 100.0 * t) + 0.5 * np.cos(2 * np.pi * 300.0 * t)
    spec = spectrogram(x, fs, segment_s=0.5)
    for f, a in ((100.0, 2.0), (300.0, 0.5)):
        row = np.argmin(np.abs(spec.frequency - f))
        assert np.allclose(spec.amplitude[row], a, rtol=1e-6)
    assert spec.time[0] == pytest.approx(0.25) and spec.level_db.max() == pytest.approx(0.0)
    gb = WIND.gearbox
    to_sun, planet = ratios(WIND)
    carrier = np.linspace(50.0, 55.0, t.size)
    # the run's line table at the record's mean speed, then each line followed along the speed
    from coupling.lines import current_sidebands, planetary_stage_lines, torque_lines
    from coupling.spectra import Line
    mean = float(np.mean(carrier))
    specs = planetary_stage_lines(characteristic_frequencies(gb, mean * to_sun, mean, mean * planet)) \
        + list(WindRotorDrive(WIND.drive, 1.0).lines({"sun": mean * to_sun, "carrier": mean}))
    table = [Line("torque", n, f, f, 0.0, 30.0) for n, f in torque_lines(specs).items()] \
        + [Line("current", n, f, f, 0.0, 30.0) for n, f in current_sidebands(specs, 50.0).items()] \
        + [Line("current", "fs+3.2kHz", 3250.0, 3250.0, 0.0, 30.0, group="rotor_circuit")]  # a converter's: fixed
    torque, current = line_tracks(table, 50.0, t, carrier, spec.time)
    assert "fs+3.2kHz" not in current
    for k, at in enumerate(spec.time):
        wc = carrier[np.argmin(np.abs(t - at))]
        f = characteristic_frequencies(gb, wc * to_sun, wc, wc * planet)  # eq. (25) at the instant's speeds
        assert torque["f_m"][k] == pytest.approx(f.f_m) and current["fs+f_m"][k] == pytest.approx(50.0 + f.f_m)
        assert torque["f_sg"][k] == pytest.approx(f.f_sg) and current["fs-f_p"][k] == pytest.approx(abs(50.0 - f.f_p))
        assert torque["3P"][k] == pytest.approx(3 * wc / WIND.drive.gear_ratio / (2 * np.pi))
    with pytest.raises(ParameterError, match="input_speed"):
        line_tracks(table, 50.0, t, 0.0 * carrier, spec.time)


def test_turbulence_without_a_seed_records_the_one_it_drew():
    wind = WindParameters(kind="turbulent", mean_speed=10.0, turbulence_intensity=0.1, generator="numpy")
    first = build_wind(wind, 5.0)
    seed = first.description["seed"]
    again = build_wind(dataclasses.replace(wind, seed=seed), 5.0)
    assert np.array_equal(first.values, again.values)


def test_wind_spectrogram_tells_f_sg_f_p_and_3p_apart(steady_run):
    """f_sg, f_p and 3P (26.1, 24.6 and 18 Hz) merged into one band on the 0-700 Hz spectrogram: a zoom panel
    with longer segments shows each track apart (several pixels), in T_em and in i_sa's sidebands."""
    from coupling import plots
    from coupling.outputs import wind_spectrogram_figure
    fig = wind_spectrogram_figure(steady_run, WIND)
    fig.canvas.draw()
    apart = []
    for ax in fig.axes:
        tracks = {l.get_label(): l for l in ax.lines if l.get_gid() == "track"}
        low = {name: line for name, line in tracks.items() if np.nanmax(line.get_ydata()) < 100.0}
        if len(low) < 3:
            continue
        px = {name: ax.transData.transform((0.0, float(np.mean(l.get_ydata()))))[1] for name, l in low.items()}
        gaps = [abs(px[a] - px[b]) for i, a in enumerate(px) for b in list(px)[i + 1:]]
        if min(gaps) >= 6.0:
            apart.append(ax.get_title())
    # T_em's f_sg, f_p, 3P and i_sa's fs±f_sg, fs±f_p, fs±3P each apart in a panel of their own
    assert any(t.startswith("T_em") for t in apart) and any(t.startswith("i_sa") for t in apart), apart
    assert {"f_sg", "f_p", "3P"} <= {l.get_label() for ax in fig.axes for l in ax.lines if l.get_gid() == "track"}
    plots.plt.close(fig)


def test_a_chain_with_a_wind_rotor_gets_the_order_spectrum_and_the_tracks(tmp_path):
    """dfig_2mw (planetary, then two parallel stages): the order spectrum counts the first stage's carrier
    revolutions, each stage's mesh lies at its tooth-count order, and the tracks follow the input speed."""
    from coupling.outputs import input_series, mesh_orders, write_wind_figures
    from coupling.spectra import line_tracks
    params = get_preset("dfig_2mw")
    # the step is not the subject: 'fixed' keeps 5e-5 s (the step rule would take a third of it for 0.1 dB)
    result = run_drivetrain(params, RunProtocol(settle_time=0.1, record_time=0.5, resolution=2.0, step=5e-5,
                                                sample_rate=20000.0, step_rule="fixed"))
    s1, s2, s3 = params.gearbox.stages
    z_r, z_s = s1.gearbox.ring.teeth, s1.gearbox.sun.teeth
    sun_per_carrier = 1.0 + z_r / z_s  # ring fixed (Willis)
    expected = {"s1.f_m": z_r, "s2.f_m": s2.wheel.teeth * sun_per_carrier,
                "s3.f_m": s3.wheel.teeth * s2.wheel.teeth / s2.pinion.teeth * sun_per_carrier}
    orders = mesh_orders(result)
    assert orders.keys() == expected.keys()
    for name, order in expected.items():
        assert orders[name] == pytest.approx(order, rel=2e-3), name
    angle, speed = input_series(result)
    assert np.allclose(speed, result.series["omega_s1_carrier"])
    torque, current = line_tracks(result.lines, params.grid.frequency, result.time, speed, result.time[::1000])
    mean_f = {line.name: line.predicted_hz for line in result.lines if line.signal == "torque"}
    ratio = speed[::1000] / np.mean(speed)
    assert np.allclose(torque["s3.f_m"], mean_f["s3.f_m"] * ratio)
    assert np.allclose(current["fs+s3.f_m"], params.grid.frequency + mean_f["s3.f_m"] * ratio)
    paths = write_wind_figures(result, tmp_path, params)
    assert paths["order_spectrum"].exists() and paths["spectrogram"].exists()
