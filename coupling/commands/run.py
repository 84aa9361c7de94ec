"""``gearsig run``: one drive-train run, its result file, spectra (PNG) and line table."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from mbs_models.validation import ParameterError

from .common import (add_protocol_arguments, add_source_arguments, add_wind_arguments, apply_fault_arguments,
                     apply_wind_options, load_source, print_json, protocol_from_args)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run", help="one drive-train run: result file, spectra (PNG) and line table",
        description="Run the drive train from the steady state of a load level and write the result file "
                    "(run.npz), the T_em and i_sa spectra (PNG), the i_sa time plot and the line table (CSV).")
    add_source_arguments(parser)
    add_protocol_arguments(parser)
    add_wind_arguments(parser)
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="write run.npz, lines.csv and the figures into DIR (created if needed); without "
                             "--out nothing is written: the line table (or --json) is printed only")
    parser.add_argument("--mat", action="store_true", help="also export the time series to MATLAB (run.mat)")
    parser.add_argument("--no-figures", action="store_true",
                        help="write run.npz and lines.csv (and a sensor setup's data) but no PNG figures: for "
                             "batch scripts, as drawing them takes about 2 s, more than a short run's solve")
    parser.add_argument("--json", action="store_true", help="print one JSON object with the run's summary")
    parser.add_argument("--quiet", action="store_true", help="no progress display on stderr")
    from .measure import add_measurement_arguments
    add_measurement_arguments(parser.add_argument_group("sensors (docs/model.md section 13; default: none)"))
    parser.set_defaults(func=run)


def prepare_output_directory(path: str) -> Path:
    """Create ``path`` if needed and check that it can be written, before any simulation time is spent."""
    if not str(path).strip():
        raise ParameterError("--out", repr(path), "is empty: give a directory name (an empty one would write "
                                                  "into the current directory)")
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".gearsig_write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise ParameterError("--out", str(out), f"cannot be written: {error.strerror or error}") from None
    return out


def created_directories(path: str | os.PathLike) -> list[Path]:
    """The directories that creating ``path`` would add (``path`` and its missing parents, deepest first)."""
    missing, here = [], Path(path).absolute()
    while not here.exists() and here != here.parent:
        missing.append(here)
        here = here.parent
    return missing


def remove_if_empty(directories: list[Path]) -> None:
    """Remove the directories a failed command created, deepest first, as long as they are empty (a
    failed run leaves no empty output directory behind; anything written into one is kept)."""
    for directory in directories:
        try:
            directory.rmdir()
        except OSError:  # not empty, or already gone: leave it
            return


def run(args) -> int:
    from ..run import Progress, RunDiverged, run_drivetrain, run_summary
    params = apply_fault_arguments(apply_wind_options(load_source(args), args), args)
    protocol = protocol_from_args(args)
    if args.mat and args.out is None:
        raise ParameterError("--mat", True, "writes run.mat into the output directory: give --out DIR")
    if args.no_figures and args.out is None:
        raise ParameterError("--no-figures", True, "leaves the figures out of --out DIR: without --out nothing "
                                                   "is written anyway")
    from ..protocol import check_run_memory
    check_run_memory(params, protocol)  # before --out is made: a run that cannot fit writes nothing
    from .measure import measure_and_write, measured_table_text, setup_from_args
    sensors = setup_from_args(args, getattr(args, "config", None))  # checked before the run
    new_directories = created_directories(args.out) if args.out is not None else []
    out = prepare_output_directory(args.out) if args.out is not None else None
    progress = None if args.quiet else Progress(protocol.total_time)
    try:
        result = run_drivetrain(params, protocol, progress=progress)
    except RunDiverged as error:
        if progress:
            progress.close()
        remove_if_empty(new_directories)
        print(f"gearsig run: error: {error}; nothing was written", file=sys.stderr)
        return 3
    except BaseException:  # bad input found late, an interrupt: nothing was written, leave nothing behind
        remove_if_empty(new_directories)
        raise
    if progress:
        progress.close()
    if out is not None:  # the figures need matplotlib, whose import costs a run without --out 0.3-0.8 s
        from ..outputs import write_run_outputs
        write_run_outputs(result, out, params, mat=args.mat, figures=not args.no_figures)
    for warning in unresolved_warnings(result.lines, protocol):
        print(f"gearsig run: warning: {warning}", file=sys.stderr)
    measured = measure_and_write(result, sensors, out, figures=not args.no_figures) if sensors is not None else None
    if args.json:
        print_json(run_summary(result) | ({"measurement": measured.summary()} if measured is not None else {}))
        return 0
    print(line_table_text(result, params.generator.rated_torque, params.grid.frequency))
    if measured is not None:
        print(measured_table_text(measured))
    if not args.quiet:
        if out is not None:
            figures = "" if args.no_figures else ", torque_spectrum.png, current_spectrum.png, current_time.png"
            print(f"wrote {os.fspath(out)}: run.npz, lines.csv{figures}")
        else:
            print("nothing written (add --out DIR for run.npz, lines.csv and the figures)", file=sys.stderr)
    return 0


# Two names of one line (a parallel stage's output speed and its pinion's rotation) are predicted from the mean
# speeds of two members, which differ by the shafts' drift: measured 1.0e-5 relative (the GRC chain's s2.f_out
# 7.82661 Hz against s2.f_pinf 7.82653 Hz). Lines closer than this fraction of their frequency are one line:
# separating them would need a record of 2/(1e-4 f), hours for lines below 10 Hz.
COINCIDE_RELATIVE = 1e-4


def coinciding_lines(lines) -> list[list]:
    """Groups (of two or more) of lines of one signal predicted at the same frequency (within
    :data:`COINCIDE_RELATIVE` of it), e.g. a chain's s2.f_out and s2.f_pinf: one physical line, two names."""
    groups: list[list] = []
    for line in sorted(lines, key=lambda l: (l.signal, l.predicted_hz)):
        if groups and groups[-1][-1].signal == line.signal and abs(groups[-1][-1].predicted_hz - line.predicted_hz) \
                <= COINCIDE_RELATIVE * max(abs(line.predicted_hz), 1e-3):
            groups[-1].append(line)
        else:
            groups.append([line])
    return [g for g in groups if len(g) > 1]


def unresolved_warnings(lines, protocol) -> list[str]:
    """The warnings on unresolved lines: lines predicted at the same frequency are said to coincide (a
    longer record cannot separate them); the others, closer than two bins to another asked-for line or
    the supply, need a longer record."""
    unresolved = [l for l in lines if not l.resolved]
    if not unresolved:
        return []
    warnings = []
    together = coinciding_lines(lines)
    same = {id(l) for group in together for l in group}
    for group in together:
        if any(not l.resolved for l in group):
            signal = "T_em" if group[0].signal == "torque" else "i_sa"
            warnings.append(f"{signal} " + " and ".join(l.name for l in group) + f" coincide (both at "
                            f"{group[0].predicted_hz:.4g} Hz): one line under two names, which no record length "
                            f"separates; their levels are the same bin")
    rest = [l for l in unresolved if id(l) not in same]
    if rest:
        warnings.append(f"{len(rest)} line(s) closer than two bins "
                        f"({2 * protocol.sample_rate / protocol.record_samples:.3g} Hz at a {protocol.record_time:g} s "
                        f"record) to another asked-for line (or the supply) cannot be told apart: "
                        + ", ".join(f"{l.signal} {l.name}" for l in rest)
                        + "; they are marked resolved: false, the table shows no level for them (lengthen --record)")
    return warnings


def line_table_text(result, rated_torque: float, supply_hz: float) -> str:
    """The line table as text: signal, line, found frequency, level (with its dB reference), height above
    the local floor; a line less than 6 dB above it is marked not detected, an unresolved one so."""
    from ..spectra import DETECTION_DB, current_db_reference, torque_db_reference
    meta = result.metadata
    speeds = meta["mean_speed_rpm"]
    if len(meta.get("stages", ())) > 1:  # a chain: the first stage's input and the last stage's output
        n = len(meta["stages"])
        params_note = (f"mean speeds: input {speeds['s1.input']:.2f} rpm, output {speeds[f's{n}.output']:.2f} rpm; "
                       f"mean T_em {meta['mean_torque_Nm']:.3f} N·m")
    else:
        params_note = (f"mean speeds: sun {speeds['sun']:.2f} rpm, carrier {speeds['carrier']:.2f} rpm; "
                       f"mean T_em {meta['mean_torque_Nm']:.3f} N·m")
    rows = [params_note]
    planar = meta.get("planar_model")
    if planar is not None and planar["model"] == "torsional":  # said, as the modes command says it
        rows.append("planar: every bearing and pin is rigid, so no member translates: the run carried the rotations "
                    "alone (the same model; metadata planar_model, pin reactions F_reaction_*)")
    rows.append(f"{'signal':<7} {'line':<16} {'Hz':>9} {'dB':>9} {'above floor':>12}")
    for l in result.lines:
        note = "" if l.detected else f"  not detected (< {DETECTION_DB:g} dB)"
        if not l.resolved:
            note += "  unresolved"
        signal = {"torque": "T_em", "current": "i_sa", "rotor_current": "i_ra"}.get(l.signal, l.signal)
        if not l.resolved:  # its bin may hold a neighbour (the 50 Hz supply reads "0.00 dB"): no level
            rows.append(f"{signal:<7} {l.name:<16} {'—':>9} {'—':>9} {'—':>9}   unresolved")
            continue
        rows.append(f"{signal:<7} {l.name:<16} {l.found_hz:>9.2f} {l.level_db:>9.2f} {l.above_floor_db:>9.1f} dB{note}")
    rows.append(f"dB: T_em in {torque_db_reference(rated_torque)}, i_sa in {current_db_reference(supply_hz)}"
                + (", i_ra in dB re its largest line (the slip frequency s·f_s)"
                   if any(l.signal == "rotor_current" for l in result.lines) else ""))
    return "\n".join(rows)
