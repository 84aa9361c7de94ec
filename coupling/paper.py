"""Everything the paper shows (docs/model.md section 7), from one call: Figs. 6 to 9 and a report.

Cases: the load study 0 %, 10 %, ..., 100 % with the varying mesh stiffness (its 100 % case is the
paper's full-load run, Figs. 6 and 7a/b) and the full load with constant stiffness (Fig. 7c).
"""
from __future__ import annotations

import csv
import functools
import io
import math
import time
from pathlib import Path
from typing import Callable

import numpy as np

from mbs_models.validation import ParameterError

from . import plots
from .outputs import ZOOM_HZ
from .parameters import DrivetrainParameters
from .protocol import RunProtocol
from .results import RunResult, write_atomically
from .run import spectra_of
from .spectra import CURRENT_LINES, DETECTION_DB, TORQUE_LINES
from .study import Case, CaseOutcome, default_workers, run_cases, with_protocol

LOAD_LEVELS = tuple(k / 10 for k in range(11))
FULL_LOAD = "load_100"
CONSTANT = "load_100_constant_stiffness"

# docs/model.md section 7: the frequencies the paper reports at full load [Hz]
PAPER_TORQUE_HZ = {"f_p": 24.6, "f_sg": 26.1, "f_m": 597.3, "3f_m": 1792.0}
PAPER_CURRENT_HZ = {"fs-f_sg": 23.9, "fs-f_p": 25.4, "fs+f_p": 74.6, "fs+f_sg": 76.1, "fs-f_m": 547.4,
                    "fs+f_m": 647.4}


def load_case_name(load: float) -> str:
    return f"load_{round(100 * load):03d}"


def paper_cases(params: DrivetrainParameters, protocol: RunProtocol | None = None,
                loads: tuple[float, ...] = LOAD_LEVELS) -> list[Case]:
    """The runs behind Figs. 6-9: the load study (varying stiffness) and full load with constant stiffness."""
    protocol = protocol or RunProtocol()
    cases = [Case(load_case_name(load), params, with_protocol(protocol, load=load)) for load in loads]
    cases.append(Case(CONSTANT, params, with_protocol(protocol, load=1.0, stiffness="constant")))
    return cases


PAPER_SERIES = ("T_em", "i_sa")  # what Figs. 6 and 7 are made from
class BatchClock:
    """The wall time the runs of a batch of ``cases`` on ``workers`` processes have left, from this machine's
    own speed. After the first finished case: its end-to-end time (its run's ``wall_s`` plus what surrounds
    it: process start, kernel compilation, writing) calibrates a case,

        left = c̄ · N / lanes − elapsed,   c̄ = mean(wall_s) · (elapsed at the first finish / its wall_s);

    once more cases have finished than there are lanes (lanes = min(workers, N)), the throughput since the
    first finish: left = (N − done) · (now − first finish) / (done − 1). No estimate before a case has
    finished (nothing measured yet). The figures and the report written after the runs are not included."""

    def __init__(self, cases: int, workers: int):
        self.cases, self.lanes = cases, max(1, min(workers, cases))
        self.start = time.perf_counter()
        self._overhead: float | None = None  # end-to-end time of a case over its run's wall_s
        self._first_finish: float | None = None  # elapsed [s] when the first case finished

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def seconds_left(self, done: int, case_seconds: list[float]) -> float | None:
        """Seconds left after ``done`` finished cases whose runs took ``case_seconds`` (their ``wall_s``)."""
        elapsed = self.elapsed()
        if done <= 0:
            return None
        if self._first_finish is None:
            self._first_finish = elapsed
        if done > self.lanes and elapsed > self._first_finish:
            return max(0.0, (self.cases - done) * (elapsed - self._first_finish) / (done - 1))
        measured = [c for c in case_seconds if c > 0.0]
        if not measured:  # no run's own time: the batch's throughput so far
            return max(0.0, elapsed / done * (self.cases - done))
        if self._overhead is None:
            self._overhead = max(1.0, elapsed / measured[0])
        per_case = self._overhead * sum(measured) / len(measured)
        return max(0.0, per_case * self.cases / self.lanes - elapsed)


def case_fingerprint(case: Case, keep_series: bool) -> str:
    """What a paper case's files depend on: its parameters and protocol (the sweep's hash), and whether it
    kept every series. ``--resume`` keeps a finished case only when this is unchanged."""
    from .case_store import fingerprint
    return f"{fingerprint(case.params, case.protocol)}:{'all_series' if keep_series else 'paper_series'}"


def _paper_case(case: Case, out: str, write_outputs: bool, keep_series: bool = False) -> CaseOutcome:
    """One of the paper's runs, in a worker: lines.csv always; run.npz only for the cases the figures are
    made from (T_em and i_sa) unless ``keep_series`` (every case, every series). A finished case (ok or
    failed) writes its marker ``summary.json`` last (:mod:`coupling.case_store`)."""
    from .case_store import finish_case, run_case, start_case
    from .outputs import write_run_outputs
    directory = Path(out) / case.name
    start_case(directory)  # made (or touched) first: the parent tells a started case by it (interrupts)

    def write(result, where: Path) -> None:
        if keep_series:
            write_run_outputs(result, where, case.params)
            return
        result.lines_to_csv(where / "lines.csv")
        if case.name in (FULL_LOAD, CONSTANT):
            result.save(where / "run.npz", series=PAPER_SERIES)

    outcome = run_case(case.name, directory, case.params, case.protocol, write)
    finish_case(directory, case.name, {"load": case.protocol.load, "stiffness": case.protocol.stiffness},
                case_fingerprint(case, keep_series), outcome.ok, outcome.error, outcome.summary)
    return outcome


SUMMARY_CSV = "summary.csv"
SUMMARY_COLUMNS = ("case", "load", "stiffness", "status", "error", "mean_speed_sun_rpm", "mean_speed_carrier_rpm",
                   "mean_torque_Nm", "wall_s")


def summary_csv_text(cases: list[Case], outcomes: list[CaseOutcome]) -> str:
    """``out/summary.csv``: one row per case (load, stiffness, status ok/failed/interrupted/not_run, the
    first line of an error, mean speeds [rpm], mean T_em [N·m], wall time [s])."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for case, outcome in zip(cases, outcomes):
        s = outcome.summary
        writer.writerow({"case": case.name, "load": case.protocol.load, "stiffness": case.protocol.stiffness,
                         "status": outcome.status,
                         "error": outcome.error.strip().splitlines()[0] if outcome.error.strip() else "",
                         **{k: (repr(s[k]) if isinstance(s.get(k), float) else s.get(k, ""))
                            for k in SUMMARY_COLUMNS[5:]}})
    return buffer.getvalue()


def _kept_cases(cases: list[Case], cases_dir: Path, keep_series: bool) -> dict[str, CaseOutcome]:
    """The cases an earlier ``gearsig paper`` into the same directory finished (ok) from the same inputs."""
    from .case_store import read_case_marker
    kept = {}
    for case in cases:
        marker = read_case_marker(cases_dir / case.name)
        if marker and marker.get("status") == "ok" and marker.get("fingerprint") == case_fingerprint(case, keep_series):
            kept[case.name] = CaseOutcome(case.name, True, marker.get("summary", {}),
                                          directory=str(cases_dir / case.name))
    return kept


def _tidy_unfinished(cases_dir: Path, outcomes: list[CaseOutcome]) -> None:
    """An interrupted or never started case leaves no directory (nor half-written temporaries) behind."""
    for outcome in outcomes:
        if outcome.status not in ("interrupted", "not_run"):
            continue
        directory = cases_dir / outcome.name
        for partial in directory.glob(".*.partial"):
            partial.unlink(missing_ok=True)
        try:
            directory.rmdir()  # only when empty: files a finished earlier run left stay
        except OSError:
            pass


def reproduce_paper(params: DrivetrainParameters, out: str | Path, workers: int | None = None,
                    protocol: RunProtocol | None = None, loads: tuple[float, ...] = LOAD_LEVELS,
                    on_done: Callable[[CaseOutcome, int, int], None] | None = None,
                    keep_series: bool = False, resume: bool = False) -> dict[str, Path]:
    """Run the paper's cases into ``out/cases`` and write the figures, ``summary.csv`` and ``report.md``
    into ``out``.

    workers : processes (default :func:`default_workers`, the available CPUs)
    keep_series : keep every case's whole result file and plots (``gearsig paper --keep-series``);
        by default only the two runs the spectra are made from keep a result file, with T_em and i_sa
    resume : keep the cases an earlier call into ``out`` finished from the same parameters, protocol and
        ``keep_series`` (their ``summary.json`` says ok); run the others

    On SIGINT/SIGTERM (:class:`~coupling.study.BatchInterrupted`, re-raised) ``summary.csv`` is written for
    what finished (statuses ok, failed, interrupted, not_run) and the unfinished cases leave no directory.
    """
    if params.is_chain:
        raise ParameterError("--config", params.name, "the paper's figures and load study are for one planetary "
                             "stage ([gearbox]); a chain of stages runs with gearsig run and gearsig sweep")
    from .study import BatchInterrupted
    out = Path(out)
    workers = default_workers() if workers is None else workers
    if 1.0 not in loads:
        loads = tuple(loads) + (1.0,)
    runner = functools.partial(_paper_case, keep_series=keep_series)
    cases = paper_cases(params, protocol, loads)
    cases_dir = out / "cases"
    kept = _kept_cases(cases, cases_dir, keep_series) if resume else {}
    to_run = [c for c in cases if c.name not in kept]
    from .study import check_pool_memory
    check_pool_memory(to_run, workers)
    try:
        ran = run_cases(to_run, cases_dir, workers=workers, on_done=on_done, runner=runner)
    except BatchInterrupted as error:
        _tidy_unfinished(cases_dir, error.outcomes)
        done = {**kept, **{o.name: o for o in error.outcomes}}
        write_atomically(out / SUMMARY_CSV, lambda tmp: tmp.write_text(
            summary_csv_text(cases, [done[c.name] for c in cases]), encoding="utf-8"))
        raise
    done = {**kept, **{o.name: o for o in ran}}
    outcomes = [done[c.name] for c in cases]
    by_name = {o.name: o for o in outcomes}
    written: dict[str, Path] = {}
    written["summary"] = write_atomically(out / SUMMARY_CSV, lambda tmp: tmp.write_text(
        summary_csv_text(cases, outcomes), encoding="utf-8"))
    rated, supply = params.generator.rated_torque, params.grid.frequency
    torque_axis = f"T_em amplitude ({plots.torque_db_reference(rated)})"
    current_axis = f"i_sa amplitude ({plots.current_db_reference(supply)})"
    full, constant = by_name[FULL_LOAD], by_name[CONSTANT]
    varying_trace = None
    if full.ok:
        result = RunResult.load(Path(full.directory) / "run.npz")
        torque, current = spectra_of(result.series, result.sample_rate, rated)
        written["fig6"] = plots.plot_spectrum(torque, [l for l in result.lines if l.signal == "torque"],
                                              out / "fig6_torque_spectrum.png",
                                              "Fig. 6: electromagnetic torque spectrum, full load", torque_axis)
        t0 = float(result.time[0])
        written["fig7a"] = plots.plot_time(result.time, {"i_sa": result.series["i_sa"]}, out / "fig7a_current_time.png",
                                           "Fig. 7a: stator current, full load", "Stator current i_sa (A)", t0, t0 + 0.2)
        varying_trace = plots.Trace(current, _figure_current_lines(result, current, supply),
                                    "varying mesh stiffness (Fig. 7b)", "tab:blue", "tab:red")
        written["fig7b"] = plots.plot_spectra([varying_trace], out / "fig7b_current_spectrum.png",
                                              "Fig. 7b: stator current spectrum, full load, varying mesh stiffness",
                                              current_axis, zoom_hz=ZOOM_HZ, supply_hz=supply)
        del result
    if constant.ok:
        result = RunResult.load(Path(constant.directory) / "run.npz")
        _, current = spectra_of(result.series, result.sample_rate, rated)
        constant_trace = plots.Trace(current, _figure_current_lines(result, current, supply),
                                     "constant mesh stiffness (Fig. 7c)", "tab:orange", "tab:brown")
        traces = [constant_trace]
        title = "Fig. 7c: stator current spectrum, full load, constant mesh stiffness"
        if varying_trace is not None:  # overlaid on Fig. 7b, its lines marked but not labelled again
            traces = [constant_trace, plots.Trace(varying_trace.spectrum, varying_trace.lines, varying_trace.label,
                                                  "tab:blue", "tab:red", labelled=False)]
            title = ("Fig. 7c: stator current spectrum, full load: constant mesh stiffness (orange) over "
                     "varying (blue, Fig. 7b)")
        written["fig7c"] = plots.plot_spectra(traces, out / "fig7c_current_spectrum_constant_stiffness.png", title,
                                              current_axis, zoom_hz=ZOOM_HZ, supply_hz=supply)
        del result
    study = [o for o in outcomes if o.name != CONSTANT and o.ok]
    study.sort(key=lambda o: o.summary["protocol"]["load"])
    if study:
        load_values = [o.summary["protocol"]["load"] for o in study]
        written["fig8"] = plots.plot_load_study(load_values, _lines(study, "torque", TORQUE_LINES),
                                                out / "fig8_torque_lines_vs_load.png",
                                                "Fig. 8: electromagnetic torque lines against load", torque_axis, rated)
        written["fig9"] = plots.plot_load_study(load_values, _lines(study, "current", CURRENT_LINES),
                                                out / "fig9_current_lines_vs_load.png",
                                                "Fig. 9: stator current sidebands against load (fs−X solid, "
                                                "fs+X dashed)", current_axis, rated)
        written["lines_vs_load"] = write_atomically(out / "lines_vs_load.csv",
                                                    lambda tmp: tmp.write_text(_load_csv(study), encoding="utf-8"))
    written["report"] = write_atomically(out / "report.md", lambda tmp: tmp.write_text(
        paper_report(params, outcomes, written), encoding="utf-8"))
    return written


def _figure_current_lines(result: RunResult, current, supply_hz: float) -> list:
    """The current lines Figs. 7b and 7c mark: the run's table and the mesh harmonics' sidebands fs ± 2 f_m,
    fs ± 3 f_m (as tall as the first-order lines), each checked for resolution against the others."""
    from mbs_models.kinematics import CharacteristicFrequencies

    from .spectra import mark_unresolved, mesh_sideband_lines
    table = [l for l in result.lines if l.signal == "current"]
    freqs = CharacteristicFrequencies(**result.metadata["characteristic_frequencies_hz"])
    search = float(result.metadata.get("protocol", {}).get("search_hz", 0.3))
    names = {l.name for l in table}
    extra = [l for l in mesh_sideband_lines(current, freqs, supply_hz, search_hz=search) if l.name not in names]
    if not extra:
        return table
    marked = mark_unresolved(table + extra, current.resolution, neighbours_hz=(supply_hz,))
    # the table's own verdicts stand (it also knows the lines crowded by other stages); the new ones get theirs
    return table + marked[len(table):]


def _lines(study: list[CaseOutcome], signal: str, names) -> dict[str, list[dict | None]]:
    return {name: [_line(o, signal, name) for o in study] for name in names}


def _line(outcome: CaseOutcome, signal: str, name: str) -> dict | None:
    for line in outcome.summary.get("lines", []):
        if line["signal"] == signal and line["name"] == name:
            return line
    return None


def _load_csv(study: list[CaseOutcome]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["load", "signal", "name", "predicted_hz", "found_hz", "level_db", "above_floor_db"])
    for o in study:
        for line in o.summary["lines"]:
            writer.writerow([o.summary["protocol"]["load"], line["signal"], line["name"], f"{line['predicted_hz']:.4f}",
                             f"{line['found_hz']:.4f}", f"{line['level_db']:.3f}", f"{line['above_floor_db']:.3f}"])
    return buffer.getvalue()


def _slope(values: list[float], loads: list[float]) -> float | None:
    """Least-squares slope of level against load over the loaded cases (>= 10 %) [dB per 10 % load]."""
    pairs = [(l, v) for l, v in zip(loads, values) if l > 0 and math.isfinite(v)]
    if len(pairs) < 3:
        return None
    x, y = np.array(pairs).T
    return float(np.polyfit(x, y, 1)[0] / 10.0)


FLAT_DB_PER_10_PERCENT = 0.2  # a trend smaller than this is "about flat"


def _trend(values: list[float], loads: list[float]) -> str:
    """The least-squares trend of level against load over the loaded cases (>= 10 %), in words."""
    slope = _slope(values, loads)
    if slope is None:
        return "not enough loaded cases"
    if abs(slope) < FLAT_DB_PER_10_PERCENT:
        return f"about flat ({slope:+.2f} dB per 10 % load)"
    return f"{'strengthens' if slope > 0 else 'weakens'} with load ({slope:+.2f} dB per 10 % load)"


def _detected_levels(study: list[CaseOutcome], signal: str, name: str) -> tuple[list[float], list[float]]:
    """Loads and levels of the cases where the line was detected (>= 6 dB above its floor) and resolved."""
    loads, levels = [], []
    for o in study:
        line = _line(o, signal, name)
        if line is not None and line["above_floor_db"] >= DETECTION_DB and line.get("resolved", True):
            loads.append(o.summary["protocol"]["load"])
            levels.append(line["level_db"])
    return loads, levels


def paper_report(params: DrivetrainParameters, outcomes: list[CaseOutcome], figures: dict[str, Path]) -> str:
    """The Markdown report: the figures, the model's frequencies beside the paper's, and where the model
    agrees with the paper or not (every verdict computed from the runs)."""
    by_name = {o.name: o for o in outcomes}
    full, constant = by_name.get(FULL_LOAD), by_name.get(CONSTANT)
    rated, supply = params.generator.rated_torque, params.grid.frequency
    torque_ref, current_ref = plots.torque_db_reference(rated), plots.current_db_reference(supply)

    def image(key: str, caption: str) -> list[str]:
        return [f"![{caption}]({figures[key].name})", ""] if key in figures else []

    md = ["# gearsig: reproduction of Daneshi-Far, Henao, Capolino (ICEM 2012)", "",
          f"Parameters: `{params.name}`. {params.citation}", "",
          f"Levels: T_em in {torque_ref}, i_sa in {current_ref}. A line less than {DETECTION_DB:g} dB above its "
          f"local noise floor counts as not detected. The model, its equations and assumptions: "
          f"`docs/model.md` in the gearsig repository (the paper's targets: section 7).", ""]
    failed = [o for o in outcomes if not o.ok]
    if failed:
        md += ["## Failed cases", ""] + [f"- `{o.name}`: {o.error.splitlines()[0]}" for o in failed] + [""]
    disagreements: list[str] = []
    if full and full.ok:
        s = full.summary
        md += ["## Full load (Figs. 6 and 7a/b)", ""]
        md += image("fig6", "Fig. 6: T_em spectrum, full load")
        md += image("fig7a", "Fig. 7a: stator current, full load")
        md += image("fig7b", "Fig. 7b: stator current spectrum, full load, varying mesh stiffness")
        md += [f"Mean speeds over the record: sun {s['mean_speed_sun_rpm']:.2f} rpm, carrier "
               f"{s['mean_speed_carrier_rpm']:.2f} rpm (paper: 1566.25 and 512 rpm); mean T_em "
               f"{s['mean_torque_Nm']:.3f} N·m (rated {rated:g} N·m). The paper quotes its frequencies at "
               f"1566.25 rpm, which belongs to 26.3 N·m (docs/model.md section 2); the model's predictions follow "
               f"from its own mean speeds, so they sit slightly below the paper's.", "",
               "| signal | line | paper (Hz) | predicted (Hz) | found (Hz) | level (dB) | above floor (dB) | agrees |",
               "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for signal, names, paper_hz in (("torque", TORQUE_LINES, PAPER_TORQUE_HZ),
                                        ("current", CURRENT_LINES, PAPER_CURRENT_HZ)):
            for name in names:
                line = _line(full, signal, name)
                if line is None:
                    continue
                ref = paper_hz.get(name)
                present = line["above_floor_db"] >= 20.0 and abs(line["found_hz"] - line["predicted_hz"]) <= 0.3
                close = ref is None or abs(line["found_hz"] - ref) <= 0.5
                verdict = ("yes" if present and close else
                           "present, frequency off by %.2f Hz" % (line["found_hz"] - ref) if present else "no: weak line")
                if not line.get("resolved", True):  # its bin may hold a neighbour: no level is shown
                    verdict = "unresolved: the record is too short to separate it from a neighbour"
                    md.append(f"| {signal} | {name} | {ref if ref is not None else '–'} | {line['predicted_hz']:.2f} | "
                              f"– | – | – | {verdict} |")
                    continue
                md.append(f"| {signal} | {name} | {ref if ref is not None else '–'} | {line['predicted_hz']:.2f} | "
                          f"{line['found_hz']:.2f} | {line['level_db']:.1f} | {line['above_floor_db']:.1f} | {verdict} |")
        md += ["", f"Levels: T_em in {torque_ref}, i_sa in {current_ref}. Absolute levels depend on the assumed "
               "transmission error (10 nm) and face width (20 mm), which the paper does not give: compare "
               "frequencies, presence and trends.", "",
               "Smallest mesh force during the record: " + ", ".join(
                   f"{k} {v:.0f} N" for k, v in s["min_mesh_force_N"].items()) + ".", ""]
    if constant and constant.ok:
        md += ["## Constant mesh stiffness (Fig. 7c)", ""]
        md += image("fig7c", "Fig. 7c: stator current spectrum, constant mesh stiffness over varying")
    if full and full.ok and constant and constant.ok:
        md += ["| line | varying (dB) | constant (dB) | change (dB) | constant: above floor (dB) |",
               "| --- | --- | --- | --- | --- |"]
        for name in CURRENT_LINES:
            a, b = _line(full, "current", name), _line(constant, "current", name)
            if a and b:
                md.append(f"| {name} | {a['level_db']:.1f} | {b['level_db']:.1f} | {b['level_db'] - a['level_db']:+.1f} | "
                          f"{b['above_floor_db']:.1f} |")
        low = [_line(run, "current", n) for run in (full, constant) for n in ("fs-f_sg", "fs+f_sg", "fs-f_p", "fs+f_p")]
        judged = all(l is not None and l.get("resolved", True) for l in low)
        mesh_drop = min(_line(full, "current", n)["level_db"] - _line(constant, "current", n)["level_db"]
                        for n in ("fs-f_m", "fs+f_m"))
        sun_kept = all(_line(constant, "current", n)["above_floor_db"] >= DETECTION_DB for n in ("fs-f_sg", "fs+f_sg"))
        planet = [_line(constant, "current", n) for n in ("fs-f_p", "fs+f_p")]
        planet_kept = [l for l in planet if l["above_floor_db"] >= DETECTION_DB]
        if not judged:
            md += ["", "The rotation sidebands are unresolved at this record length (closer than two bins to each "
                   "other or to the fundamental), so whether they remain with constant stiffness cannot be judged "
                   "here: run with the default 10 s record.", ""]
        else:
            md += ["", "The paper: with constant stiffness only the output-shaft (sun) rotation sidebands fs±f_sg "
                   f"remain. The model: the mesh sidebands fall by at least {mesh_drop:.1f} dB; the sun sidebands "
                   f"{'remain' if sun_kept else 'do not stay above the floor'}; the planet sidebands fs±f_p "
                   + ("remain (" + ", ".join(f"{l['name']} {l['above_floor_db']:.0f} dB above the floor"
                                              for l in planet_kept) + ")." if planet_kept else "disappear."), ""]
            if planet_kept:
                text = ("**Disagreement:** with constant mesh stiffness the fs±f_p sidebands remain in the model "
                        f"({', '.join(l['name'] for l in planet_kept)} detected), while the paper says only the sun "
                        "sidebands remain. In the model they come from the planet term e_b,p cos(θ_p − φ_p) of the "
                        "transmission error, eq. (17) (docs/model.md section 3.6): it turns once per planet "
                        "revolution (f_p) and acts through the mean mesh stiffness, so it stays when the stiffness "
                        "is constant.")
                disagreements.append(text)
                md += [text, ""]
            elif mesh_drop >= 40 and sun_kept:
                md += ["This agrees with the paper.", ""]
            else:
                md += ["This does not fully agree with the paper.", ""]
    study = sorted([o for o in outcomes if o.ok and o.name != CONSTANT], key=lambda o: o.summary["protocol"]["load"])
    if len(study) >= 3:
        md += ["## Load study (Figs. 8 and 9)", ""]
        md += image("fig8", "Fig. 8: T_em lines against load")
        md += image("fig9", "Fig. 9: stator current sidebands against load")
        md += ["The paper reports that the rotation-related lines weaken and the mesh-related lines strengthen as "
               "the load grows. The model (least-squares trend of the level over the loaded cases where the line "
               f"is detected, >= {DETECTION_DB:g} dB above its floor, and resolved):", ""]
        for signal, names in (("torque", TORQUE_LINES), ("current", CURRENT_LINES)):
            for name in names:
                loads, levels = _detected_levels(study, signal, name)
                md.append(f"- {signal} `{name}`: {_trend(levels, loads)}")
        rotation = {}
        for name in ("f_sg", "f_p"):
            loads, levels = _detected_levels(study, "torque", name)
            rotation[name] = _slope(levels, loads)
        not_falling = {n: v for n, v in rotation.items() if v is not None and v > -FLAT_DB_PER_10_PERCENT}
        if not_falling:
            words = ", ".join(f"{n} {'about flat' if abs(v) < FLAT_DB_PER_10_PERCENT else 'rising'} "
                              f"({v:+.2f} dB per 10 % load)" for n, v in not_falling.items())
            text = (f"**Disagreement:** the torque's rotation lines do not fall with load in the model ({words}), "
                    "while the paper says the rotation-related lines weaken as the load grows. In the model these "
                    "lines come from the sun and planet terms of the transmission error, eq. (17), an imposed "
                    "displacement whose amplitude does not depend on the load (docs/model.md section 3.6).")
            disagreements.append(text)
            md += ["", text]
        md += ["", "Every number is in `lines_vs_load.csv`."]
    if disagreements:
        md += ["", "## Disagreements with the paper", ""] + [f"{k}. {d.replace('**Disagreement:** ', '')}"
                                                            for k, d in enumerate(disagreements, start=1)]
    md += ["", "## Files", ""] + [f"- [`{p.name}`]({p.name})" for key, p in figures.items() if key != "report"]
    md += ["- `cases/<case>/`: each run's line table (`lines.csv`); the full-load runs also their result file "
           "(`run.npz`, T_em and i_sa; every series of every case with `gearsig paper --keep-series`)"]
    return "\n".join(md) + "\n"
