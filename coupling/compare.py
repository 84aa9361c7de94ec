"""Healthy against faulty (docs/model.md section 9): two runs' spectra overlaid and every fault line's rise.

:func:`compare_results` takes two run results A (the reference, usually healthy) and B (usually faulty). The
fault lines are those B's and A's faults declare (:func:`coupling.fault_lines.fault_line_specs`), or every
family's when neither run has a fault. Each line is found in B's spectrum (the largest bin within
± search_hz of its prediction at B's mean speeds, :func:`coupling.spectra.find_line`); A's level is read at
that same bin, so

    rise_db = L_B(bin) − L_A(bin)   [dB]

with both levels in the same reference (T_em: dB re the rated torque; i_sa: dB re its largest line, each
run's own). ``above_floor_b_db`` is B's height above its local floor (median of ± 5 Hz outside ± 1 Hz).
Both records must have the same frequency bins (same record length and sampling rate).

:func:`severity_levels` and :func:`plot_severity` read a sweep directory (``gearsig sweep --vary
faults[0].severity=...``) and give each fault line's level against the severity.
"""
from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from mbs_models.kinematics import CharacteristicFrequencies
from mbs_models.validation import ParameterError

from .fault_lines import chain_fault_line_specs, fault_line_specs
from .lines import current_sidebands, torque_lines
from .results import RunResult, write_atomically
from .spectra import Spectrum, find_line

JSON_KEYS = ("signal", "name", "predicted_hz", "level_a_db", "level_b_db", "rise_db", "above_floor_b_db")
# a fault line: optional i_sa sideband, optional stage prefix of a chain (sK.), optional mesh sideband
FAULT_LINE_NAME = re.compile(r"^(fs[+-])?(s\d+\.)?(f_m[+-])?\d*f_(sf|pf|rf|c|se|pinf|whf)$")


@dataclass(frozen=True)
class LineComparison:
    """One fault line in both runs: its B-side bin's level in A and in B [dB], the rise B − A [dB] and B's
    height above its floor [dB]."""

    signal: str
    name: str
    predicted_hz: float
    found_hz: float
    level_a_db: float
    level_b_db: float
    rise_db: float
    above_floor_b_db: float

    def as_dict(self) -> dict:
        """The ``gearsig compare --json`` object (exactly :data:`JSON_KEYS`)."""
        d = asdict(self)
        return {key: d[key] for key in JSON_KEYS}


@dataclass(frozen=True)
class Comparison:
    """Two runs compared: their spectra and the fault-line table."""

    torque_a: Spectrum
    torque_b: Spectrum
    current_a: Spectrum
    current_b: Spectrum
    lines: list[LineComparison]
    label_a: str = "A"
    label_b: str = "B"
    rated_torque: float = 26.0  # N·m, T_em's dB reference
    supply_hz: float = 50.0

    def as_json(self) -> dict:
        return {"lines": [line.as_dict() for line in self.lines]}


def _params_of(result: RunResult):
    from .config import loads_config
    return loads_config(result.metadata["parameters_toml"], source="run.npz parameters")


def _protocol_value(result: RunResult, key: str, default):
    return result.metadata.get("protocol", {}).get(key, default)


def _chain_measured(result: RunResult) -> list[dict[str, float]]:
    """A chain run's mean speeds per stage {"input", "output", ("planet")} [rad/s] from its metadata [rpm]."""
    speeds = result.metadata["mean_speed_rpm"]
    out = []
    for k in range(1, len(result.metadata["stages"]) + 1):
        out.append({key: speeds[f"s{k}.{key}"] * math.pi / 30.0 for key in ("input", "output", "planet")
                    if f"s{k}.{key}" in speeds})
    return out


def drive_train_signature(params) -> dict[str, object]:
    """What makes two runs the same drive train for a comparison: per stage its type, teeth and number of
    planets (they set every line's frequency), and the generator's pole pairs and rated power. Mesh settings,
    transmission error, material, faults and fidelity may differ: those are what a comparison looks at."""
    from mbs_models.gearbox import as_chain, model_of
    signature: dict[str, object] = {}
    for k, stage in enumerate(as_chain(params.gearbox).stages, start=1):
        model = model_of(stage)  # the stage's gears and their families from its own protocol
        teeth: dict[str, int] = {}
        count: dict[str, int] = {}
        for gear, z in model.gear_teeth().items():
            family = model.gear_family(gear)
            teeth.setdefault(family, z)
            count[family] = count.get(family, 0) + 1
        signature[f"stage {k}"] = ", ".join(f"Z_{n} = {z}" for n, z in teeth.items()) + "".join(
            f", {c} {n}s" for n, c in count.items() if c > 1)
    signature["generator"] = (f"{params.generator.pole_pairs} pole pairs, "
                              f"{params.generator.rated_power / 1e3:g} kW")
    return signature


def check_same_drive_train(params_a, params_b) -> None:
    """Refuse to compare runs of different drive trains (:func:`drive_train_signature`): their lines sit at
    other frequencies, so B's fault lines read in A's spectrum are not rises but two different machines."""
    sig_a, sig_b = drive_train_signature(params_a), drive_train_signature(params_b)
    if sig_a != sig_b:
        keys = list(dict.fromkeys([*sig_a, *sig_b]))
        differences = [f"{k}: {sig_a.get(k, 'none')} against {sig_b.get(k, 'none')}" for k in keys
                       if sig_a.get(k) != sig_b.get(k)]
        raise ParameterError("compare", f"{params_a.name} against {params_b.name}",
                             "the two runs are of different drive trains (" + "; ".join(differences) + "): a "
                             "comparison reads B's lines in A's spectrum, which means nothing across gearboxes; "
                             "give --allow-different to compare them anyway")


def compare_results(a: RunResult, b: RunResult, label_a: str = "A", label_b: str = "B",
                    search_hz: float | None = None, allow_different: bool = False) -> Comparison:
    """Compare run A (reference) with run B (module doc). Refuses records whose frequency bins differ, and
    runs of different drive trains unless ``allow_different`` (:func:`check_same_drive_train`)."""
    from .run import spectra_of
    params_a, params_b = _params_of(a), _params_of(b)
    if not allow_different:
        check_same_drive_train(params_a, params_b)
    if a.time.size != b.time.size or not math.isclose(a.sample_rate, b.sample_rate, rel_tol=1e-9):
        raise ParameterError("compare", f"{a.time.size} and {b.time.size} samples at {a.sample_rate:g} and "
                             f"{b.sample_rate:g} Hz", "the two runs need the same record length and sampling rate "
                                                      "(the same frequency bins)")
    torque_a, current_a = spectra_of(a.series, a.sample_rate, params_a.generator.rated_torque)
    torque_b, current_b = spectra_of(b.series, b.sample_rate, params_b.generator.rated_torque)
    faults = tuple(params_b.faults) + tuple(params_a.faults)
    if params_b.is_chain:  # every stage's fault lines, named sK. (docs/model.md section 10)
        specs = chain_fault_line_specs(params_b.gearbox, faults, _chain_measured(b), which="auto" if faults else "all")
    else:
        freqs = CharacteristicFrequencies(**b.metadata["characteristic_frequencies_hz"])
        specs = fault_line_specs(freqs, faults, params_b.gearbox, "auto" if faults else "all")
    search = search_hz if search_hz is not None else float(_protocol_value(b, "search_hz", 0.3))
    lines: list[LineComparison] = []
    for signal, spec_a, spec_b, predictions in (
            ("torque", torque_a, torque_b, torque_lines(specs)),
            ("current", current_a, current_b, current_sidebands(specs, params_b.grid.frequency))):
        for name, predicted in predictions.items():
            if predicted + search >= spec_b.frequency[-1]:
                continue
            found, level_b, height = find_line(spec_b, predicted, search)
            k = int(np.argmin(np.abs(spec_a.frequency - found)))
            level_a = float(spec_a.level_db[k])
            lines.append(LineComparison(signal, name, float(predicted), found, level_a, level_b, level_b - level_a,
                                        height))
    return Comparison(torque_a, torque_b, current_a, current_b, lines, label_a, label_b,
                      params_b.generator.rated_torque, params_b.grid.frequency)


def comparison_csv_text(comparison: Comparison) -> str:
    rows = ["signal,name,predicted_hz,found_hz,level_a_db,level_b_db,rise_db,above_floor_b_db"]
    for l in comparison.lines:
        rows.append(f"{l.signal},{l.name},{l.predicted_hz:.4f},{l.found_hz:.4f},{l.level_a_db:.3f},"
                    f"{l.level_b_db:.3f},{l.rise_db:.3f},{l.above_floor_b_db:.3f}")
    return "\n".join(rows) + "\n"


def _stagger(xs: Sequence[float], span: float, gap: float = 0.06) -> list[int]:
    """Label tiers so that labels closer than ``gap`` × axis span stack instead of overlapping."""
    tiers, previous, tier = [], -math.inf, 0
    for x in xs:
        tier = tier + 1 if x - previous < gap * span else 0
        previous = x
        tiers.append(tier % 6)
    return tiers


def plot_comparison(comparison: Comparison, signal: str, path, title: str = "") -> Path:
    """Overlay of A's and B's spectrum of ``signal`` ('torque' or 'current') with the fault lines marked (PNG)."""
    from . import plots  # Agg backend
    return plots._save(comparison_figure(comparison, signal, title), path)


def comparison_figure(comparison: Comparison, signal: str, title: str = ""):
    """The open figure of :func:`plot_comparison`. A (the reference) is drawn on top as a thin dark line
    over B's wider, lighter one, so where the two coincide both stay visible."""
    from . import plots  # Agg backend
    plt = plots.plt
    lines = sorted((l for l in comparison.lines if l.signal == signal), key=lambda l: l.found_hz)
    spec_a, spec_b = ((comparison.torque_a, comparison.torque_b) if signal == "torque"
                      else (comparison.current_a, comparison.current_b))
    top = max([l.found_hz for l in lines], default=1000.0)
    low = min([l.found_hz for l in lines], default=0.0)
    fmax = min(float(spec_b.frequency[-1]), 1.1 * top + 10.0)
    fmin = max(0.0, 0.9 * low - 10.0) if signal == "current" else 0.0
    keep = (spec_b.frequency >= fmin) & (spec_b.frequency <= fmax)
    fig, ax = plt.subplots(figsize=(11, 5))
    f = spec_b.frequency[keep]
    ax.plot(f, spec_b.level_db[keep], lw=1.6, color="tab:red", alpha=0.55, zorder=2, label=f"{comparison.label_b}")
    ax.plot(f, spec_a.level_db[keep], lw=0.6, color="0.1", zorder=3, label=f"{comparison.label_a}")
    visible = np.concatenate([spec_a.level_db[keep], spec_b.level_db[keep]])
    lo, hi = float(np.percentile(visible, 1)), float(visible.max())
    span = fmax - fmin
    tiers = _stagger([l.found_hz for l in lines], span, gap=0.15)
    levels = 1 + max(tiers, default=0)
    for line, tier in zip(lines, tiers):
        ax.axvline(line.found_hz, color="tab:blue", lw=0.5, ls=":")
        # labels in a band above the curves (axes-fraction height), one tier per close neighbour
        right = line.found_hz > fmin + 0.85 * span  # near the right edge: the label runs leftwards
        ax.text(line.found_hz, 0.97 - 0.055 * tier, f" {line.name} {line.rise_db:+.0f} dB ",
                transform=ax.get_xaxis_transform(), ha="right" if right else "left", va="top", fontsize=6.5,
                color="tab:blue")
    band = 0.07 + 0.055 * levels  # the fraction of the axes the labels take
    ax.set_ylim(lo - 5.0, hi + (hi - lo + 5.0) * band / (1.0 - band) + 3.0)
    ax.set_xlim(fmin, fmax)
    ax.set_xlabel("Frequency (Hz)")
    reference = (plots.torque_db_reference(comparison.rated_torque) if signal == "torque"
                 else plots.current_db_reference(comparison.supply_hz))
    ax.set_ylabel(f"Amplitude ({reference})")
    name = "Electromagnetic torque T_em" if signal == "torque" else "Stator current i_sa"
    ax.set_title(title or f"{name}: {comparison.label_a} against {comparison.label_b} (fault lines: rise of B)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)  # outside: no overlap with the data
    fig.tight_layout()
    return fig


def write_comparison(comparison: Comparison, out) -> dict[str, Path]:
    """Write ``compare.csv``, ``compare.json`` and the two overlays (``compare_torque.png``,
    ``compare_current.png``) into ``out``, each whole or not at all."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return {
        "csv": write_atomically(out / "compare.csv",
                                lambda tmp: tmp.write_text(comparison_csv_text(comparison), encoding="utf-8")),
        "json": write_atomically(out / "compare.json", lambda tmp: tmp.write_text(
            json.dumps(comparison.as_json(), indent=1) + "\n", encoding="utf-8")),
        "torque": plot_comparison(comparison, "torque", out / "compare_torque.png"),
        "current": plot_comparison(comparison, "current", out / "compare_current.png"),
    }


# ------------------------------------------------------------------------------------------ severity
def severity_levels(sweep_dir) -> tuple[str, list[float], dict[str, list[float]]]:
    """From a sweep directory with one variation: (its name, its values, {``signal:line``: levels [dB]}) for
    every fault line of the summary table (summary.csv), in grid order."""
    sweep_dir = Path(sweep_dir)
    try:
        manifest = json.loads((sweep_dir / "sweep.json").read_text(encoding="utf-8"))
        with open(sweep_dir / "summary.csv", newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except OSError as error:
        raise ParameterError("--severity", str(sweep_dir), f"is not a finished sweep directory: {error}") from None
    names = [v["name"] for v in manifest.get("variations", [])]
    if len(names) != 1:
        raise ParameterError("--severity", str(sweep_dir), f"needs a sweep of one variation, this one has {names}")
    name = names[0]
    rows = [r for r in rows if r.get("status", "ok") == "ok"]
    values = [float(r[name]) for r in rows]
    order = np.argsort(values)
    levels: dict[str, list[float]] = {}
    for column in rows[0] if rows else []:
        parts = column.split(":")
        if len(parts) == 3 and parts[2] == "level_db" and FAULT_LINE_NAME.match(parts[1]):
            levels[f"{parts[0]}:{parts[1]}"] = [float(rows[k][column]) if rows[k][column] else math.nan
                                                 for k in order]
    return name, [values[k] for k in order], levels


def severity_lines(sweep_dir) -> dict[str, list[dict]]:
    """Per ``signal:line`` of :func:`severity_levels` (same order): {level_db, above_floor_db, resolved} at each
    severity, from summary.csv (a level the run could not tell from its floor must not be drawn as data)."""
    sweep_dir = Path(sweep_dir)
    name, values, levels = severity_levels(sweep_dir)
    with open(sweep_dir / "summary.csv", newline="", encoding="utf-8") as handle:
        rows = [r for r in csv.DictReader(handle) if r.get("status", "ok") == "ok"]
    order = np.argsort([float(r[name]) for r in rows])

    def number(row, column):
        return float(row[column]) if row.get(column) else math.nan
    out = {}
    for key in levels:
        out[key] = [{"level_db": number(rows[k], f"{key}:level_db"),
                     "above_floor_db": number(rows[k], f"{key}:above_floor_db"),
                     "resolved": rows[k].get(f"{key}:resolved", "true").strip().lower() not in ("false", "0")}
                    for k in order]
    return out


def plot_severity(sweep_dir, path, lines: Sequence[str] | None = None) -> Path:
    """Each fault line's level against the severity of a one-variation sweep (T_em and i_sa panels), PNG.
    ``lines``: which ``signal:name`` to draw (default: the harmonics f_xf, 2f_xf, 3f_xf and fs±f_xf)."""
    from . import plots
    return plots._save(severity_figure(sweep_dir, lines), path)


def severity_figure(sweep_dir, lines: Sequence[str] | None = None):
    """The open figure of :func:`plot_severity`: the levels drawn as the load study draws them
    (:func:`coupling.plots.draw_levels`: a line less than 6 dB above its floor is a hollow marker at its
    floor, never a point of the curve)."""
    from . import plots
    plt = plots.plt
    name, values, levels = severity_levels(sweep_dir)
    heights = severity_lines(sweep_dir)
    from .config import loads_config
    manifest = json.loads((Path(sweep_dir) / "sweep.json").read_text(encoding="utf-8"))
    base = loads_config(manifest["parameters_toml"], source="sweep.json parameters")
    rated_torque, supply_hz = base.generator.rated_torque, base.grid.frequency
    if lines is None:
        lines = [k for k in levels if re.match(r"^(torque:(s\d+\.)?\d?f_|current:fs[+-](s\d+\.)?f_)(sf|pf|rf|c|pinf|whf)$",
                                               k)]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), dpi=plots.DPI)
    for ax, signal, reference in ((axes[0], "torque", plots.torque_db_reference(rated_torque)),
                                  (axes[1], "current", plots.current_db_reference(supply_hz))):
        panel = {key.split(":")[1]: heights[key] for key in lines if key.startswith(signal + ":")}
        ylim = plots.level_axis_range(panel)
        hollow_any, below_any = plots.draw_levels(ax, values, panel, ylim)
        ax.set_ylim(*ylim)
        ax.set_xlabel(name)
        ax.set_ylabel(f"Amplitude ({reference})")
        ax.set_title("T_em" if signal == "torque" else "i_sa")
        ax.grid(alpha=0.3)
        ax.legend(handles=plots.level_legend_handles(ax, hollow_any, below_any), fontsize=6.5,
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.suptitle("Fault lines against severity")
    fig.tight_layout()
    return fig
