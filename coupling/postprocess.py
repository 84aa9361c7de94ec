"""From a solved drive train to its result: series, spectra, line table, metadata (docs/model.md section 6).

One post-processor for every gearbox (a chain of stages; the paper's single stage is a chain of one). It asks
each element for its part: every stage for its series, mean speeds and lines
(:mod:`mbs_models.gearbox`'s stage protocol), every fault for its lines (:mod:`mbs_models.faults`), the drive
for its lines and record. The generator's currents and T_em come from the recorded fluxes and rotor angle: by
the run kernel's own lines compiled over every sample when the run's kernels were compiled
(:func:`electrical.machine_kernel.compiled_machine_series`), else by :mod:`electrical.machine`'s numpy forms
(the same to rounding); then everything is low-pass filtered and decimated to the output rate so nothing
above its Nyquist frequency folds back into the spectra.
"""
from __future__ import annotations

import math
import platform
from dataclasses import asdict

import exudyn as exu
import numpy as np

from electrical.grid import phase_voltages
from electrical.machine import currents as machine_currents
from electrical.machine import electromagnetic_torque_from_flux
from mbs_models.gearbox import describe_chain, stage_prefix
from mbs_models.kernel_cache import compiles_series

from .config import dump_config
from .diagnosis import RunDiverged
from .lines import LineSpec, current_sidebands
from .parameters import DrivetrainParameters
from .protocol import RunProtocol
from .results import RunResult
from .spectra import Spectrum, amplitude_spectrum, current_line_frequencies, lines_from_specs, mark_unresolved

from . import __version__  # one source: pyproject.toml (coupling/__init__.py)

SERIES_UNITS = {"T_em": "N·m", "i_s": "A", "i_r": "A", "v_s": "V", "theta": "rad", "omega": "rad/s",
                "delta": "m", "F": "N", "P": "W"}
RPM = 30.0 / math.pi


def _version(package: str) -> str:
    """A package's installed version without importing it (scipy's import alone costs 0.1-0.6 s): from the name
    of its ``<name>-<version>.dist-info`` directory on sys.path (what importlib.metadata finds first, without
    its parse of the METADATA file, 0.01 s), else importlib.metadata's answer."""
    import os
    import sys
    prefix = package.replace("-", "_").lower() + "-"
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for name in names:
            if name.endswith(".dist-info") and name.lower().startswith(prefix):
                return name[len(prefix):-len(".dist-info")]
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(package)
    except PackageNotFoundError:
        return "not installed"


def _stored(mbs, sensor: int) -> np.ndarray:
    return np.asarray(mbs.GetSensorStoredData(sensor))


def _decimate(x: np.ndarray, factor: int) -> np.ndarray:
    """Low-pass filter (zero phase, FIR of 20 × factor taps) and keep every ``factor``-th sample along axis 0.

    Both ends are extended by their odd reflection (2 x_0 − x_k; filtfilt's 'odd' padding) over the filter's
    length first: the FIR's own zero padding pulled the last samples of the record towards 0 (measured: 200 N
    off a 500 N mean force on the last sample at 5 steps a sample; 0.009 N with the reflection)."""
    if factor == 1:
        return x
    import scipy.signal  # here, not at the top: 0.6 s of import that the default step (factor 1) never needs
    taps = 20 * factor
    pad = min(taps, x.shape[0] - 1)
    pad -= pad % factor  # whole output samples, so that output k stays input k·factor
    head = 2.0 * x[:1] - x[pad:0:-1]
    tail = 2.0 * x[-1:] - x[-2:-pad - 2:-1]
    y = scipy.signal.decimate(np.concatenate([head, x, tail], axis=0), factor, n=taps, ftype="fir", axis=0,
                              zero_phase=True)
    return y[pad // factor:][:-(-x.shape[0] // factor)]


def line_specs(params: DrivetrainParameters, measured: list[dict[str, float]] | None = None,
               input_speed: float | None = None, fault_lines: str = "auto", drive=None) -> list[LineSpec]:
    """The LineSpec catalogue of a run, from what each element declares at the measured mean speeds (per stage,
    the stage's ``mean_speeds``) or at the rigid motion of ``input_speed`` [rad/s]: every stage's lines
    (:func:`mbs_models.gearbox.chain_lines`: the paper's names for a single stage, ``sK.`` in a chain), the drive's
    (``drive.lines``: by member name, ``speeds['carrier']`` being the first stage's input), then the faults'
    (:func:`mbs_models.faults.chain_fault_line_specs`; ``fault_lines = 'all'``: every stage's families)."""
    from .fault_lines import chain_fault_line_specs
    from mbs_models.gearbox import as_chain, chain_lines, model_of
    chain = as_chain(params.gearbox)
    if measured is None:
        w, measured = float(input_speed or 0.0), []
        for stage in chain.stages:
            model = model_of(stage)
            measured.append(model.rigid_speeds(w))
            w *= model.kinematic_ratio
    specs = list(chain_lines(chain, 0.0, measured))
    if drive is not None:
        first = measured[0]
        speeds = {**{k: v for k, v in first.items()}, "carrier": first["input"],
                  "sun": measured[-1]["output"] if len(chain.stages) > 1 else first.get("sun", first["output"])}
        specs += list(drive.lines(speeds))
    return specs + chain_fault_line_specs(chain, params.faults, measured, which=fault_lines)


def mark_crowded_lines(lines, bin_hz: float, supply_hz: float, search_hz: float = 0.0):
    """A line table with ``resolved = False`` on lines that cannot be credited to one line
    (:func:`coupling.spectra.mark_unresolved`, per signal): predicted within the search window plus the
    window's main lobe (``search_hz`` + 2 bins of ``bin_hz`` [Hz]; at least 2 bins) of another line — of
    another stage or of the same one —, or that close to 0 Hz in T_em or to the supply ``supply_hz`` in i_sa."""
    from .spectra import RESOLVE_BINS
    bins = max(RESOLVE_BINS, search_hz / bin_hz + RESOLVE_BINS)
    return (mark_unresolved([l for l in lines if l.signal == "torque"], bin_hz, bins, (0.0,))
            + mark_unresolved([l for l in lines if l.signal == "current"], bin_hz, bins, (supply_hz,)))


def highest_line_hz(specs, supply_hz: float) -> float:
    """The highest frequency [Hz] of a catalogue's torque lines and their first-order i_sa sidebands."""
    return max([sp.frequency_hz for sp in specs] + list(current_sidebands(specs, supply_hz).values()))


def spectra_of(series: dict[str, np.ndarray], sample_rate: float, rated_torque: float) -> tuple[Spectrum, Spectrum]:
    """T_em in dB relative to the rated torque, i_sa in dB relative to its largest line (docs/model.md section 6)."""
    return (amplitude_spectrum(series["T_em"], sample_rate, reference=rated_torque),
            amplitude_spectrum(series["i_sa"], sample_rate))


def _unit_of(name: str) -> str:
    """The unit of a series by its name: the longest key of SERIES_UNITS that the name is or starts with
    (``T_em``, ``i_sa`` → ``i_s``, ``omega_sun`` → ``omega``, ``F_sp0`` → ``F``)."""
    for key in sorted(SERIES_UNITS, key=len, reverse=True):
        if name == key or name.startswith(key + "_") or (len(key) == 3 and name.startswith(key)):
            return SERIES_UNITS[key]
    return ""


def provenance(params: DrivetrainParameters, protocol: RunProtocol) -> dict:
    """What a result needs to be reproduced: gearsig's and its dependencies' versions, the parameters as TOML
    and the protocol."""
    return {"gearsig_version": __version__,
            "versions": {"python": platform.python_version(), "exudyn": exu.__version__, "numpy": np.__version__,
                         "scipy": _version("scipy"), "platform": platform.platform()},
            "parameters_toml": dump_config(params), "protocol": asdict(protocol)}


def post_process(mbs, params: DrivetrainParameters, protocol: RunProtocol, items) -> RunResult:
    """The run's :class:`RunResult` from the solved ``mbs`` and its :class:`coupling.drivetrain.DrivetrainItems`."""
    gen, grid = params.generator, params.grid
    gearbox = items.gearbox
    chain, models = gearbox.chain, gearbox.models
    alone = len(chain.stages) == 1
    flux_data = _stored(mbs, items.flux_sensor)
    t_all, psi = flux_data[:, 0], flux_data[:, 1:7]
    expected = protocol.number_of_steps + 1
    if t_all.size != expected or not np.allclose(np.diff(t_all), protocol.step, rtol=1e-6, atol=1e-12):
        raise RunDiverged(float(t_all[-1]), "the solver's sampling",
                          f"{t_all.size} samples instead of {expected} at a fixed step of {protocol.step:g} s")
    # the record: the last record_time seconds, decimation × record_samples solver samples
    d = protocol.decimation
    start = protocol.number_of_steps - d * protocol.record_samples + 1
    first = start - 1
    fast: dict[str, np.ndarray] = {}  # at the solver's rate: filtered before decimation
    slow: dict[str, np.ndarray] = {}  # angles and speeds: sampled
    stage_meta, measured = [], []
    for k, (model, st_items) in enumerate(zip(models, gearbox.stages), start=1):
        series, meta = model.record(mbs, st_items, first, items.bearing_sensors[k - 1])
        prefix = stage_prefix(chain, k, "_")
        for name, values in series.items():
            if not np.all(np.isfinite(values)):
                row = int(np.argmax(~np.isfinite(values)))
                raise RunDiverged(float(t_all[min(row, t_all.size - 1)]), f"{prefix}{name}", "non-finite state")
            key = _series_name(name, prefix)
            (slow if name.startswith(("theta_", "omega_")) else fast)[key] = values
        if not alone:  # the chain's names of its ends' speeds
            cols = model.end_columns()
            names = model.member_names(st_items)
            slow[f"omega_s{k}_in"], slow[f"omega_s{k}_out"] = series[f"omega_{names[cols[0]]}"], \
                series[f"omega_{names[cols[1]]}"]
        stage_meta.append(meta)
        measured.append(model.mean_speeds(st_items, mbs, first))
    if not np.all(np.isfinite(psi)):
        row = int(np.argmax(~np.all(np.isfinite(psi), axis=1)))
        raise RunDiverged(float(t_all[row]), "generator fluxes", "non-finite state")
    last_model, last_items = models[-1], gearbox.stages[-1]
    if items.rotor_sensors is None:
        names = last_model.member_names(last_items)
        rotor_angle = slow[_series_name(f"theta_{names[last_model.end_columns()[1]]}", stage_prefix(chain, len(models), "_"))]
        rotor_speed = slow[_series_name(f"omega_{names[last_model.end_columns()[1]]}", stage_prefix(chain, len(models), "_"))]
    else:  # the rotor behind a shaft: its coordinate follows the output's reference motion
        rotor_angle = _stored(mbs, items.rotor_sensors[0])[:, 1] + items.rotor_reference_speed * t_all
        rotor_speed = _stored(mbs, items.rotor_sensors[1])[:, 1] + items.rotor_reference_speed
    if not np.all(np.isfinite(rotor_angle)):
        raise RunDiverged(float(t_all[-1]), "the generator rotor", "non-finite state")
    t_em, i_all = _machine_series(gen, psi, rotor_angle, _compiled_kernels_ran(gearbox.stages))
    fast = {"T_em": t_em,
            **{name: i_all[:, k] for k, name in enumerate(("i_sa", "i_sb", "i_sc", "i_ra", "i_rb", "i_rc"))}, **fast}
    rotor_circuit = getattr(items, "rotor_circuit", None)
    fed = rotor_circuit is not None and rotor_circuit.kind != "shorted"   # a shorted rotor's result stays today's
    if fed:  # v_ra, stator P_s and Q_s, rotor power P_r (docs/model.md section 14)
        fast.update(rotor_circuit.series(t_all, i_all, phase_voltages(grid, t_all)))
    # filter over the whole run (the filter's start-up lies in the settling time), then keep the record
    keep = slice(first, None, d)
    n_rec = protocol.record_samples
    series = {name: _decimate(values, d)[first // d:][:n_rec] if d > 1 else values[keep][:n_rec]
              for name, values in fast.items()}
    time = t_all[keep][:n_rec]
    series["v_sa"] = phase_voltages(grid, time, phases=1)[:, 0]
    for name, values in slow.items():
        series[name] = values[keep][:n_rec]
    if not alone:
        series["omega_generator"] = rotor_speed[keep][:n_rec]
    torque_spectrum, current_spectrum = spectra_of(series, protocol.sample_rate, gen.rated_torque)
    specs = line_specs(params, measured, fault_lines=protocol.fault_lines, drive=items.drive)
    if fed:  # the circuit's own lines (a converter's sampling) and the slip of the record's mean speed
        slip = 1.0 - gen.pole_pairs * float(np.mean(rotor_speed[first:])) / grid.angular_frequency
        circuit_specs, circuit_current = rotor_circuit.line_specs(grid.frequency, slip, specs)
        specs = specs + circuit_specs
    higher: dict[str, float] = {}
    if protocol.current_order > 1:  # eq. (36) beyond first order, of each planetary stage's base lines
        for k, (model, speeds) in enumerate(zip(models, measured), start=1):
            freqs = model.frequencies(speeds)  # None for a stage without eq. (25)'s set (a parallel pair)
            if freqs is not None:
                prefix = stage_prefix(chain, k)
                first_order = current_line_frequencies(freqs, grid.frequency, 1, prefix)
                higher.update({name: f for name, f in current_line_frequencies(
                    freqs, grid.frequency, protocol.current_order, prefix).items()
                    if name not in first_order})
    if fed:
        higher = {**higher, **circuit_current}
    lines = lines_from_specs(torque_spectrum, current_spectrum, specs, grid.frequency, protocol.search_hz, higher)
    if not alone:
        lines = mark_crowded_lines(lines, torque_spectrum.resolution, grid.frequency, protocol.search_hz)
    if fed:  # the rotor-current table around s·f_s, i_ra in dB re its largest line
        rotor_spectrum = amplitude_spectrum(series["i_ra"], protocol.sample_rate)
        lines = lines + rotor_circuit.rotor_current_lines(rotor_spectrum, grid.frequency, slip,
                                                          [sp for sp in specs if sp.group != "rotor_circuit"],
                                                          protocol.search_hz)
    rec = slice(first, None)
    planar = getattr(items, "planar_model", None)  # how a planar run was built (mbs_models.planar.planar_model)
    metadata = {**provenance(params, protocol),
                "mean_torque_Nm": float(np.mean(series["T_em"])),
                "faults": [{"kind": type(f).KIND, **asdict(f)} for f in params.faults],
                "fidelity": gearbox.stages[0].fidelity if planar is None else "planar",
                "stiffness": protocol.stiffness,
                # the speed's spread over the record: std of the generator rotor's speed in % of its mean (the
                # line table's predictions use the mean speeds)
                "speed_spread_percent": float(100.0 * np.std(rotor_speed[rec]) / abs(np.mean(rotor_speed[rec])))}
    if planar is not None:
        metadata["planar_model"] = planar
    description = describe_chain(chain, measured[0]["input"], items.input_torque)
    metadata["stages"], metadata["ratio"] = description["stages"], description["ratio"]
    if alone:
        meta = stage_meta[0]
        metadata["start"] = {"speed_sun_rpm": items.start.speed * RPM, "torque_Nm": items.start.torque,
                             "carrier_torque_Nm": items.input_torque}
        metadata["mean_speed_rpm"] = {name: measured[0][name] * RPM for name in models[0].member_names(gearbox.stages[0])}
        freqs = models[0].frequencies(measured[0])
        metadata["characteristic_frequencies_hz"] = (asdict(freqs) if freqs is not None else
                                                     {sp.name: sp.frequency_hz for sp in specs})
        metadata.update(meta)
    else:
        metadata["start"] = {"speed_generator_rpm": items.start.speed * RPM, "torque_Nm": items.start.torque,
                             "input_torque_Nm": items.input_torque}
        metadata["mean_speed_rpm"] = {f"s{k}.{key}": w * RPM for k, m in enumerate(measured, start=1)
                                      for key, w in m.items()}
        metadata["characteristic_frequencies_hz"] = {sp.name: sp.frequency_hz for sp in specs}
        for key in ("min_mesh_force_N", "mean_mesh_force_N"):
            metadata[key] = {f"s{k}.{name}": v for k, meta in enumerate(stage_meta, start=1)
                             for name, v in meta.get(key, {}).items()}
        for key in ("load_sharing", "load_sharing_factor", "waveform", "mesh_law_healthy", "bearing_force_N",
                    "rigid_bearings", "reaction_force_N"):
            values = {f"s{k}": meta[key] for k, meta in enumerate(stage_meta, start=1) if key in meta}
            if values:
                metadata[key] = values
    metadata["series_units"] = {name: _unit_of(name) for name in series}
    if fed:
        from .rotor_circuits import ROTOR_SERIES_UNITS
        metadata["series_units"].update({k: v for k, v in ROTOR_SERIES_UNITS.items() if k in series})
        metadata["rotor_circuit"] = rotor_circuit.metadata()
    # the series of the chain's input member (the first stage's input end): order tracking and line tracks
    first_input = models[0].member_names(gearbox.stages[0])[models[0].end_columns()[0]]
    prefix = stage_prefix(chain, 1, "_")
    metadata["input_series"] = {"angle": _series_name(f"theta_{first_input}", prefix),
                                "speed": _series_name(f"omega_{first_input}", prefix)}
    if hasattr(items.drive, "summary"):  # a wind rotor: the record's wind, rotor speed, λ and C_p
        angle_all, speed_all = slow[metadata["input_series"]["angle"]], slow[metadata["input_series"]["speed"]]
        metadata.update(_drive_record(mbs, items, t_all[rec], speed_all[rec], time,
                                      angle_all[keep][:n_rec], speed_all[keep][:n_rec], series, metadata))
    return RunResult(time=time, series=series, lines=lines, metadata=metadata)


def _compiled_kernels_ran(stages) -> bool:
    """True when a stage ran on compiled kernels (then the post-processing's series are compiled too)."""
    return any(compiles_series(getattr(st.extra.get("kernels"), "backend", None)) for st in stages
               if isinstance(getattr(st, "extra", None), dict))


def _machine_series(gen, psi, rotor_angle, compiled: bool):
    """(T_em [N·m], the six phase currents [A], samples × 6) from the fluxes and the rotor's mechanical angle:
    eq. (9) and i = L(θ)⁻¹ψ at θ = P·angle; compiled (electrical.machine_kernel.compiled_machine_series, the
    run kernel's own lines) when the run's kernels were, else numpy (the same to rounding)."""
    if compiled:
        from electrical.machine_kernel import compiled_machine_series
        out = compiled_machine_series(gen, psi, rotor_angle)
        if out is not None:
            return out
    theta_el = gen.pole_pairs * rotor_angle
    return electromagnetic_torque_from_flux(gen, psi, theta_el), machine_currents(gen, psi, theta_el)


def _series_name(name: str, prefix: str) -> str:
    """A stage's series name in the result: ``F_sp0`` alone, ``F_s1_sp0`` in a chain (the prefix after the
    quantity), ``theta_s2_wheel``; the bearings' ``F_bearing_sun_x`` likewise."""
    if not prefix:
        return name
    quantity, _, rest = name.partition("_")
    return f"{quantity}_{prefix}{rest}"


def _drive_record(mbs, items, t_rec, input_speed_rec, time, angle, speed, series, metadata) -> dict:
    """A rotor drive's record summary (coupling.drives.WindRotorDrive.summary), its operating point, and the
    series of its wind [m/s] and torque [N·m, on the first stage's input] at the output samples, from the state
    of the coordinate it acts on: the input member (``angle``, ``speed`` at the output samples), or a hub behind a
    low-speed shaft (then also omega_hub, theta_hub: the hub referred to the input member, g Ω_rotor, g θ_rotor)."""
    drive, point = items.drive, items.operating_point
    hub = drive.hub_state(mbs) if hasattr(drive, "hub_state") else None
    if hub is not None:
        angle, speed = np.interp(time, hub[0], hub[1]), np.interp(time, hub[0], hub[2])
        series["theta_hub"], series["omega_hub"] = angle, speed
        keep = (hub[0] >= t_rec[0] - 1e-12)
        input_speed_rec = hub[2][keep]
        t_rec = hub[0][keep]
    out = drive.summary(t_rec, input_speed_rec)
    out["operating_point"] = {"wind_mps": point.wind_speed, "rotor_speed_rpm": point.rotor_speed * RPM,
                              "carrier_speed_rpm": point.carrier_speed * RPM,
                              "tip_speed_ratio": point.tip_speed_ratio, "power_coefficient": point.power_coefficient,
                              "generator_torque_Nm": point.generator.torque}
    series["wind_speed"] = drive.wind.series(time)
    series["T_drive"] = drive.torque_series(time, angle, speed)
    metadata["series_units"].update(wind_speed="m/s", T_drive="N m",
                                    **({"theta_hub": "rad", "omega_hub": "rad/s"} if hub is not None else {}))
    return out
