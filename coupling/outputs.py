"""What a run writes to its directory: result file, line table, spectra and time plots."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from .parameters import DrivetrainParameters
from .results import RunResult
from .run import spectra_of

# the series the figures of a run are made from (what sweeps and the paper keep without --keep-series)
PLOT_SERIES = ("T_em", "i_sa", "i_sb", "i_sc")
ZOOM_HZ = 100.0  # the current spectrum's zoom panel: the supply and the rotation sidebands


def write_run_outputs(result: RunResult, out: Path, params: DrivetrainParameters, mat: bool = False,
                      prefix: str = "", series: Sequence[str] | None = None, compress: bool = False,
                      figures: bool = True) -> dict[str, Path]:
    """Write ``run.npz``, ``lines.csv``, the T_em and i_sa spectra and the i_sa time plot into ``out``;
    every file is written whole or not at all. Returns the paths by kind.

    series : the series ``run.npz`` keeps (default all; :data:`PLOT_SERIES` is what the figures need);
        stored as :meth:`RunResult.save` describes (float32 where the spectra lose nothing)
    compress : compress ``run.npz`` (slower; about 20 % smaller)
    figures : write the PNG figures
    """
    out = Path(out)
    paths = {"result": result.save(out / f"{prefix}run.npz", series=series, compress=compress),
             "lines": result.lines_to_csv(out / f"{prefix}lines.csv")}
    if mat:
        paths["mat"] = result.to_mat(out / f"{prefix}run.mat")
    if figures:
        paths.update(write_run_figures(result, out, params, prefix))
    return paths


SPECTRUM_HZ = 2000.0  # the spectra's band by default: the paper's figures; wider when a listed line lies above


def spectrum_band_hz(lines, nyquist_hz: float, default_hz: float = SPECTRUM_HZ) -> float:
    """The upper end [Hz] of a spectrum figure: ``default_hz``, or beyond it up to the next 100 Hz past 1.05 ×
    the highest listed line (a chain's s3.3f_m lies at 2066 Hz), never above the Nyquist frequency."""
    highest = max((l.predicted_hz for l in lines), default=0.0)
    band = max(default_hz, math.ceil(1.05 * highest / 100.0) * 100.0)
    return min(band, nyquist_hz)


def write_run_figures(result: RunResult, out: Path, params: DrivetrainParameters, prefix: str = "") -> dict[str, Path]:
    """The T_em and i_sa spectra (the current with a 0-100 Hz zoom panel) and the stator-current time plot."""
    from . import plots  # matplotlib: imported only where a figure is drawn
    torque, current = spectra_of(result.series, result.sample_rate, params.generator.rated_torque)
    torque_lines = [l for l in result.lines if l.signal == "torque"]
    current_lines = [l for l in result.lines if l.signal == "current"]
    load = result.metadata["protocol"]["load"]
    stiffness = result.metadata.get("stiffness", "varying")
    drive = f"wind {result.metadata['mean_wind_mps']:.1f} m/s" if "mean_wind_mps" in result.metadata \
        else f"load {100 * load:.0f} %"
    label = f"{params.name}, {drive}, {stiffness} mesh stiffness"
    t0 = float(result.time[0])
    supply = params.grid.frequency
    paths = {
        "torque_spectrum": plots.plot_spectrum(
            torque, torque_lines, out / f"{prefix}torque_spectrum.png", f"Electromagnetic torque spectrum ({label})",
            f"T_em amplitude ({plots.torque_db_reference(params.generator.rated_torque)})",
            max_hz=spectrum_band_hz(torque_lines, result.sample_rate / 2.0)),
        "current_spectrum": plots.plot_spectrum(
            current, current_lines, out / f"{prefix}current_spectrum.png", f"Stator current i_sa spectrum ({label})",
            f"i_sa amplitude ({plots.current_db_reference(supply)})", zoom_hz=ZOOM_HZ, supply_hz=supply,
            max_hz=spectrum_band_hz(current_lines, result.sample_rate / 2.0)),
        "current_time": plots.plot_time(result.time, {k: result.series[k] for k in ("i_sa", "i_sb", "i_sc")
                                                      if k in result.series},
                                        out / f"{prefix}current_time.png", f"Stator currents ({label})",
                                        "Stator current (A)", t0, t0 + 0.2),
    }
    # a wind rotor: signatures under changing speed, for a single stage and a chain alike
    if "mean_wind_mps" in result.metadata:
        paths.update(write_wind_figures(result, out, params, prefix))
    return paths


def input_series_names(result: RunResult) -> dict[str, str]:
    """The series names of the chain's input member, {"angle", "speed"} (``metadata['input_series']``; a result
    written before it was recorded: the paper stage's carrier)."""
    return result.metadata.get("input_series") or {"angle": "theta_carrier", "speed": "omega_carrier"}


def input_series(result: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """(angle [rad], speed [rad/s]) of the chain's input member over the record (:func:`input_series_names`)."""
    names = input_series_names(result)
    return result.series[names["angle"]], result.series[names["speed"]]


def mesh_orders(result: RunResult) -> dict[str, float]:
    """Each stage's mesh order on the input member's angle, f_m / f_in (the paper's stage: Z_r), from the line
    table's predictions at the record's mean input speed: name → order [cycles per input revolution]."""
    _, speed = input_series(result)
    f_in = abs(float(np.mean(speed))) / (2.0 * math.pi)
    return {line.name: line.predicted_hz / f_in for line in result.lines
            if line.signal == "torque" and (line.name == "f_m" or line.name.endswith(".f_m"))}


def write_wind_figures(result: RunResult, out: Path, params: DrivetrainParameters, prefix: str = "") -> dict[str, Path]:
    """``order_spectrum.png`` (T_em over the input member's angle, each stage's mesh at its order f_m/f_in: Z_r
    for the paper's stage) and ``spectrogram.png`` (:func:`wind_spectrogram_figure`)."""
    from . import plots  # matplotlib: imported only where a figure is drawn
    from .spectra import order_spectrum
    series, rated = result.series, params.generator.rated_torque
    wind = f"mean wind {result.metadata['mean_wind_mps']:.2f} m/s, speed spread {result.metadata['speed_spread_percent']:.2f} %"
    angle, _ = input_series(result)
    orders = order_spectrum(series["T_em"], angle, reference=rated)
    marks = mesh_orders(result)
    if set(marks) == {"f_m"}:  # the paper's stage: the mesh at the ring's tooth count, and its second harmonic
        marks = {"mesh Z_r": marks["f_m"], "2 Z_r": 2.0 * marks["f_m"]}
    top = max(marks.values(), default=float(orders.frequency[-1]) / 3.5)
    shaft = input_series_names(result)["angle"][len("theta_"):].replace("_", " ")
    paths = {"order_spectrum": plots.plot_order_spectrum(
        orders, out / f"{prefix}order_spectrum.png", f"T_em over the {shaft} angle ({params.name}, {wind})",
        f"T_em amplitude ({plots.torque_db_reference(rated)})", marks=marks,
        max_order=min(3.5 * top, float(orders.frequency[-1])), shaft=shaft)}
    paths["spectrogram"] = plots._save(wind_spectrogram_figure(result, params), out / f"{prefix}spectrogram.png")
    return paths


def wind_spectrogram_figure(result: RunResult, params: DrivetrainParameters):
    """T_em and i_sa short-time spectra of a wind run with the line tracks predicted from the instantaneous
    speeds, each with a zoom panel below 100 Hz whose segments are long enough to tell f_sg, f_p and 3P
    (and their i_sa sidebands) apart: bins a third of their smallest spacing, at most half the record."""
    from . import plots  # matplotlib: imported only where a figure is drawn
    from .spectra import line_tracks, spectrogram
    series, rated = result.series, params.generator.rated_torque
    wind = f"mean wind {result.metadata['mean_wind_mps']:.2f} m/s, speed spread {result.metadata['speed_spread_percent']:.2f} %"
    record = float(result.time[-1] - result.time[0])
    segment = min(0.5, record / 4.0)
    t0 = float(result.time[0])
    torque = spectrogram(series["T_em"], result.sample_rate, segment, reference=rated, t0=t0)
    current = spectrogram(series["i_sa"], result.sample_rate, segment, t0=t0)
    _, speed = input_series(result)
    tracks_t, tracks_i = line_tracks(result.lines, params.grid.frequency, result.time, speed, torque.time, segment)
    # the first-order lines (the harmonics of f_m would crowd the panel): each stage's rotations, mesh and 3P
    keep_t = {k: v for k, v in tracks_t.items() if k.rsplit(".", 1)[-1] in ("f_sg", "f_p", "f_m", "f_in", "f_out", "3P")}
    # f_p, f_sg and 3P lie within a few Hz of each other (24.6, 26.1, 18 Hz at rated wind): one band at the
    # short segments that follow the speed. Zoom panels with segments long enough for bins of a third of
    # their smallest spacing (at most half the record) tell them apart, in T_em and in i_sa's sidebands.
    low_t = {k: v for k, v in keep_t.items() if np.nanmax(v) < ZOOM_HZ}
    spacing = min((abs(float(np.mean(a)) - float(np.mean(b))) for i, a in enumerate(low_t.values())
                   for b in list(low_t.values())[i + 1:]), default=1.0)
    long_segment = min(max(3.0 / max(spacing, 1e-3), segment), record / 2.0)
    torque_zoom = spectrogram(series["T_em"], result.sample_rate, long_segment, reference=rated, t0=t0)
    current_zoom = spectrogram(series["i_sa"], result.sample_rate, long_segment, t0=t0)
    tracks_tz, tracks_iz = line_tracks(result.lines, params.grid.frequency, result.time, speed, torque_zoom.time,
                                       long_segment)
    top_t = max((float(np.nanmax(v)) for v in low_t.values()), default=ZOOM_HZ / 2.0)
    band_t = (0.0, min(ZOOM_HZ, 10.0 * math.ceil(1.3 * top_t / 10.0)))
    supply = params.grid.frequency
    low_i = {k: v for k, v in tracks_iz.items() if np.nanmax(np.abs(v - supply)) < ZOOM_HZ / 2.0}
    reach = max((float(np.nanmax(np.abs(v - supply))) for v in low_i.values()), default=ZOOM_HZ / 2.0)
    reach = 5.0 * math.ceil(1.15 * reach / 5.0)
    band_i = (max(0.0, supply - reach), supply + reach)  # the sidebands around the supply, as wide as they reach
    zoom = f"{long_segment:.3g} s segments, {1.0 / long_segment:.2g} Hz bins"
    panels = [
        plots.SpectrogramPanel("Electromagnetic torque T_em", torque, keep_t, plots.torque_db_reference(rated)),
        plots.SpectrogramPanel(f"T_em, {band_t[0]:g} to {band_t[1]:g} Hz ({zoom})", torque_zoom,
                               {k: v for k, v in tracks_tz.items() if k in low_t}, plots.torque_db_reference(rated),
                               band_hz=band_t, track_time=torque_zoom.time),
        plots.SpectrogramPanel("Stator current i_sa", current, {k: v for k, v in tracks_i.items() if k[3:] in keep_t},
                               plots.current_db_reference(supply)),
        plots.SpectrogramPanel(f"i_sa, {band_i[0]:g} to {band_i[1]:g} Hz ({zoom})", current_zoom, low_i,
                               plots.current_db_reference(supply), band_hz=band_i, track_time=torque_zoom.time),
    ]
    return plots.spectrogram_figure(panels, torque.time, f"Short-time spectra ({params.name}, {wind})")
