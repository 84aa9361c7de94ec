"""Detectability: the smallest fault a sensor setup detects, from a severity sweep (docs/model.md section 13).

A severity sweep (``gearsig sweep --fault ... --vary faults[0].severity=...``) leaves one ``run.npz`` per
case. :func:`detectability` measures every finished case with one :class:`~coupling.measurement.MeasurementSetup`
(no run again: a sensor is an element of the result) and, for each fault line (the names of
:data:`coupling.compare.FAULT_LINE_NAME`) and each channel, finds the **smallest detected severity**: the
smallest swept severity from which the line is detected at that severity *and at every larger one of the
sweep* (so a single noise excursion at a low severity does not count; with the same seed in every case the
noise realisation is common to all of them). None when no severity qualifies.

The record length is an axis without re-running: ``record`` takes the last that many seconds of each
case's record; the load is an axis of the sweep itself (``--vary load=...`` as a second sweep).
"""
from __future__ import annotations

import csv
import io
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from mbs_models.validation import ParameterError

from .measurement import MeasurementSetup, MeasurementWarning, measure


@dataclass
class DetectabilityStudy:
    """Measured fault lines over a severity sweep: ``table`` holds dicts with channel, name, severity,
    level_db, floor_db, threshold_db, detected and model_level_db (the line's level in the run's own table,
    from the solver's series: what a perfect sensor would read), one per case, line and channel."""

    severity_name: str
    setup_name: str
    seed: int
    record_s: float | None
    severities: list[float]
    table: list[dict] = field(default_factory=list)
    db_references: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)

    @property
    def channels(self) -> list[str]:
        return sorted({r["channel"] for r in self.table})

    def line_names(self, channel: str) -> list[str]:
        return sorted({r["name"] for r in self.table if r["channel"] == channel})

    def rows(self, channel: str, name: str) -> list[dict]:
        return sorted((r for r in self.table if r["channel"] == channel and r["name"] == name),
                      key=lambda r: r["severity"])

    def smallest_detected(self, channel: str, name: str) -> float | None:
        """The smallest severity from which ``name`` is detected in ``channel`` at it and every larger
        severity of the sweep; None when the largest is not detected, or when the line is "detected" in
        the healthy case (severity 0) too: then it is no sign of the fault (:meth:`present_when_healthy`)."""
        if self.present_when_healthy(channel, name):
            return None
        smallest = None
        for row in reversed(self.rows(channel, name)):
            if not row["detected"]:
                break
            smallest = row["severity"]
        return smallest

    def present_when_healthy(self, channel: str, name: str) -> bool:
        """True when the sweep has a healthy case (severity 0) and the line passes the rule there: a false
        alarm of the rule (a strong neighbour's skirt, an offset's line) or a line the fault does not make."""
        rows = self.rows(channel, name)
        return bool(rows) and rows[0]["severity"] == 0.0 and rows[0]["detected"]

    def reference(self, channel: str) -> str:
        return self.db_references.get(channel, "dB")

    def summary(self) -> dict:
        """channel → line → smallest detected severity (None: not detected at any swept severity)."""
        return {c: {n: self.smallest_detected(c, n) for n in self.line_names(c)} for c in self.channels}

    def as_json(self) -> dict:
        return {"severity": self.severity_name, "setup": self.setup_name, "seed": self.seed, "record_s": self.record_s,
                "severities": self.severities, "smallest_detected_severity": self.summary(),
                "db_references": self.db_references, "rows": self.table, "warnings": self.warnings,
                "skipped_cases": self.skipped}

    def csv_text(self) -> str:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(["channel", "name", "severity", "level_db", "floor_db", "threshold_db", "detected",
                         "smallest_detected_severity"])
        for c in self.channels:
            for n in self.line_names(c):
                smallest = self.smallest_detected(c, n)
                for r in self.rows(c, n):
                    writer.writerow([c, n, f"{r['severity']:g}", f"{r['level_db']:.3f}", f"{r['floor_db']:.3f}",
                                     f"{r['threshold_db']:.3f}", "true" if r["detected"] else "false",
                                     "" if smallest is None else f"{smallest:g}"])
        return buffer.getvalue()


def _case_results(sweep_dir: Path):
    """(severity name, [(severity, case directory)]) of a finished one-variation sweep."""
    try:
        manifest = json.loads((sweep_dir / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise ParameterError("--severity", str(sweep_dir), f"is not a sweep directory (sweep.json: {error})") from None
    variations = manifest.get("variations", [])
    if len(variations) != 1:
        raise ParameterError("--severity", str(sweep_dir),
                             f"needs a sweep of one variation, this one has {[v['name'] for v in variations]}")
    name = variations[0]["name"]
    cases = []
    for case in manifest.get("cases", []):
        directory = sweep_dir / "cases" / case
        try:
            marker = json.loads((directory / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue  # not finished
        if marker.get("status") != "ok":
            continue
        cases.append((float(marker["values"][name]), directory))
    return name, sorted(cases)


def detectability(sweep_dir, setup: MeasurementSetup, record: float | None = None, seed: int | None = None,
                  lines=None, include_true_torque: bool = False) -> DetectabilityStudy:
    """Measure every finished case of the severity sweep in ``sweep_dir`` with ``setup`` (the last
    ``record`` seconds; ``seed`` overrides the setup's) and tabulate the fault lines (module doc).
    ``lines``: the names to keep (default: every fault line, :data:`coupling.compare.FAULT_LINE_NAME`);
    ``include_true_torque``: also the solver's T_em under the same rule (no sensor)."""
    import dataclasses

    from .compare import FAULT_LINE_NAME
    from .results import RunResult
    from .spectra import current_db_reference, torque_db_reference
    sweep_dir = Path(sweep_dir)
    name, cases = _case_results(sweep_dir)
    if len(cases) < 2:
        raise ParameterError("--severity", str(sweep_dir), f"has {len(cases)} finished case(s): a detectability "
                                                           f"study needs at least two severities")
    if record is not None:
        setup = dataclasses.replace(setup, spectrum=dataclasses.replace(setup.spectrum, record=float(record)))
    if seed is not None:
        setup = dataclasses.replace(setup, seed=int(seed))
    study = DetectabilityStudy(name, setup.name, setup.seed, setup.spectrum.record, [s for s, _ in cases])
    for severity, directory in cases:
        path = directory / "run.npz"
        if not path.is_file():
            study.skipped.append(f"{directory.name}: no run.npz (sweep with outputs 'full' or 'data')")
            continue
        result = RunResult.load(path)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", MeasurementWarning)
            m = measure(result, setup)
        for w in caught:
            text = f"{directory.name}: {w.message}"
            if text not in study.warnings:
                study.warnings.append(text)
        model = {(l.signal, l.name): l.level_db for l in result.lines}  # the run's own table: no sensor
        for line in m.lines:
            if line.channel == "T_em" and not include_true_torque:
                continue  # the solver's T_em, no sensor: the reference beside T_est, not a channel
            keep = (line.name in lines) if lines is not None else bool(FAULT_LINE_NAME.match(line.name))
            if not keep:
                continue
            study.table.append({"channel": line.channel, "name": line.name, "severity": severity,
                                "level_db": line.level_db, "floor_db": line.floor_db,
                                "threshold_db": line.threshold_db, "detected": line.detected,
                                "model_level_db": model.get((line.signal, line.name))})
        for channel in {l.channel for l in m.lines}:
            torque = any(l.signal == "torque" for l in m.lines if l.channel == channel)
            study.db_references[channel] = (torque_db_reference(m.rated_torque) if torque
                                            else current_db_reference(m.supply_hz))
    return study


def write_detectability(study: DetectabilityStudy, out, channels=None) -> dict:
    """``detectability.json``, ``detectability.csv`` and ``detectability.png`` into ``out`` (atomically)."""
    from .measurement_plots import plot_detectability
    from .results import write_atomically
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return {"json": write_atomically(out / "detectability.json", lambda tmp: tmp.write_text(
                json.dumps(study.as_json(), indent=1) + "\n", encoding="utf-8")),
            "csv": write_atomically(out / "detectability.csv",
                                    lambda tmp: tmp.write_text(study.csv_text(), encoding="utf-8")),
            "figure": plot_detectability(study, out / "detectability.png", channels)}


def detectability_text(study: DetectabilityStudy) -> str:
    """The smallest detected severity of each fault line in each channel, as text."""
    rows = [f"sensor setup '{study.setup_name}' (seed {study.seed}"
            + (f", last {study.record_s:g} s" if study.record_s else "") + f"); severity = {study.severity_name}, "
            f"swept {', '.join(f'{s:g}' for s in study.severities)}"]
    for c in study.channels:
        for n in study.line_names(c):
            s = study.smallest_detected(c, n)
            best = max(study.rows(c, n), key=lambda r: r["severity"])
            margin = best["level_db"] - best["floor_db"] - best["threshold_db"]
            short = (f"; the model's line {best['model_level_db'] - best['floor_db'] - best['threshold_db']:+.1f} dB"
                     if best.get("model_level_db") is not None else "")
            verdict = (f"detected from {s:g}" if s is not None else
                       "passes the rule when healthy too: no sign of the fault" if study.present_when_healthy(c, n)
                       else "not detected")
            rows.append(f"{c:<6} {n:<14} " + verdict
                        + f"   (at {best['severity']:g}: {margin:+.1f} dB against the threshold{short})")
    return "\n".join(rows)
