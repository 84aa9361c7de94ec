"""What a run writes to its directory: result file, line table, spectra and time plots."""
from __future__ import annotations

from pathlib import Path

from . import plots
from .parameters import DrivetrainParameters
from .results import RunResult
from .run import spectra_of


def write_run_outputs(result: RunResult, out: Path, params: DrivetrainParameters, mat: bool = False,
                      prefix: str = "") -> dict[str, Path]:
    """Write ``run.npz``, ``lines.csv``, the T_em and i_sa spectra and the i_sa time plot into ``out``;
    every file is written whole or not at all. Returns the paths by kind."""
    out = Path(out)
    torque, current = spectra_of(result.series, result.sample_rate, params.generator.rated_torque)
    torque_lines = [l for l in result.lines if l.signal == "torque"]
    current_lines = [l for l in result.lines if l.signal == "current"]
    load = result.metadata["protocol"]["load"]
    stiffness = result.metadata.get("stiffness", "varying")
    label = f"{params.name}, load {100 * load:.0f} %, {stiffness} mesh stiffness"
    t0 = float(result.time[0])
    paths = {
        "result": result.save(out / f"{prefix}run.npz"),
        "lines": result.lines_to_csv(out / f"{prefix}lines.csv"),
        "torque_spectrum": plots.plot_spectrum(torque, torque_lines, out / f"{prefix}torque_spectrum.png",
                                               f"Electromagnetic torque spectrum ({label})",
                                               "Amplitude (dB re rated torque)"),
        "current_spectrum": plots.plot_spectrum(current, current_lines, out / f"{prefix}current_spectrum.png",
                                                f"Stator current i_sa spectrum ({label})",
                                                "Amplitude (dB re largest line)"),
        "current_time": plots.plot_time(result.time, {"i_sa": result.series["i_sa"], "i_sb": result.series["i_sb"],
                                                      "i_sc": result.series["i_sc"]},
                                        out / f"{prefix}current_time.png", f"Stator currents ({label})",
                                        "Stator current (A)", t0, t0 + 0.2),
    }
    if mat:
        paths["mat"] = result.to_mat(out / f"{prefix}run.mat")
    return paths
