"""Parameter sweeps: one drive train, a grid of values of some of its parameters, one run per grid point.
(The grammar of a variation below is :mod:`coupling.variations`; this module plans, runs and collects.)

A variation names what it varies and lists the values:

- a protocol field by its name (``load``, ``settle_time``, ``record_time``, ``step``, ...; ``protocol.load``
  is accepted too), or
- any numeric parameter by its configuration path, as in a TOML file: ``gearbox.mesh.damping_ratio``,
  ``gearbox.transmission_error.amplitude_sun``, ``generator.rotor_resistance``, a rotor drive's wind
  ``wind.mean_speed`` (short for ``drive.wind.mean_speed``); an array element by its
  index, ``gearbox.planet_angles[1]``, ``grid.harmonics[0].amplitude``; and ``gearbox.number_of_planets``
  (the config file's convenience key: that many equally spaced planets); a fault's keys by its index,
  ``faults[0].stiffness_loss``, and ``faults[0].severity``, which names that fault's severity key
  (``stiffness_loss`` of a crack given by a loss or of a pit, ``depth`` of a crack given by a depth,
  ``tangential_error`` of a position error, ``eccentricity``): the case names and summary columns use
  that key's name.

Values are written ``START:STOP:STEP`` (STOP included when it lands on the grid) or as a list
``V1,V2,...``. Each value may carry a unit of the parameter's dimension as in configuration files
(``gearbox.material.face_width=10mm:30mm:5mm``, ``gearbox.planet_angles[1]=115deg:125deg:5deg``); a
plain number is in the unit the parameter is stored in (SI, speeds in rpm), and a dimensionless
parameter takes plain numbers only. Several variations make a grid (Cartesian product, the last one
varying fastest).

Every case is rebuilt through the configuration layer (:func:`coupling.config.from_dict`, and the
:class:`~coupling.protocol.RunProtocol` constructor for protocol fields), so each one passes every check
a configuration file would; a case that cannot be built (a gearbox that does not close) or cannot run
(a load beyond pull-out, a diverged run) is recorded as failed with its error and the others go on.

Layout of the output directory ``out``::

    sweep.json               what was asked: base parameters (TOML), protocol, variations, case names
    summary.csv              one row per case (written at the end, atomically)
    cases/<case>/            one directory per case, named from its values (``load=0.5__gearbox...``)
        parameters.toml      the case's parameters (``gearsig run --config`` reads it)
        run.npz, lines.csv, *.png   the run's outputs (see ``outputs`` of :func:`sweep`)
        error.txt            a failed case's error
        summary.json         written last, atomically: the case is over (status ok, failed, or interrupted
                             by SIGINT/SIGTERM)

``resume=True`` skips the cases whose ``summary.json`` says ok and was made from the same parameters
and protocol; failed and missing cases run again.

Example (a notebook)::

    from coupling.presets import get_preset
    from coupling.protocol import RunProtocol
    from coupling.sweep import sweep
    result = sweep(get_preset("daneshi_far_2012"), {"load": "0.2:1:0.2",
                   "gearbox.mesh.damping_ratio": [0.05, 0.1]}, out="study", workers=2)
    result.column("torque:f_m:level_db")
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import os
import re
import sys
import time
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from mbs_models.validation import ParameterError


from .config import dump_config, from_dict
from .parameters import DrivetrainParameters
from .preflight import check_run
from .protocol import RunProtocol
from .sweep_results import SUMMARY_CSV, SweepResult
from .case_store import (ERROR_FILE, MARKER, json_default, finish_case, fingerprint,  # noqa: F401
                         read_case_marker, run_case, start_case, write_json, write_text)
from .study import BatchInterrupted, Case, CaseOutcome, default_workers, run_cases
from .variations import (MAX_CASES, MAX_VALUES, Variation, VariationsLike, _resolve, _Target,  # noqa: F401
                         parse_variation, parse_variations)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

OUTPUT_MODES = ("full", "data", "lines")
PARAMETERS_FILE = "parameters.toml"
MANIFEST = "sweep.json"
CASES_DIR = "cases"
INSTALL_HINT = 'pip install "gearsig[distributed]"'

_PROTOCOL_FIELDS = {f.name for f in dataclasses.fields(RunProtocol)}
_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")
_PLAIN_NUMBER = re.compile(r"^\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*$")


# ------------------------------------------------------------------------------------------ cases
@dataclass(frozen=True)
class SweepCase(Case):
    """A :class:`~coupling.study.Case` of a sweep: also its grid values, its fingerprint (a hash of its
    parameters and protocol, so --resume never keeps a case made from other inputs) and what to write."""

    values: tuple[tuple[str, float | int], ...] = ()
    fingerprint: str = ""
    outputs: str = "full"
    keep_series: bool = False


@dataclass(frozen=True)
class SweepPoint:
    """One grid point: its name, values, and the case to run, or why none could be built."""

    name: str
    values: dict[str, float | int]
    case: SweepCase | None
    error: str = ""


def _format_value(value: float | int) -> str:
    return str(value) if isinstance(value, int) else repr(float(value))


def case_name(values: Mapping[str, float | int]) -> str:
    """The stable directory name of a grid point, from its values in name order:
    ``gearbox.mesh.damping_ratio=0.07__load=0.5``."""
    # sorted: the name must not depend on the order of the --vary options, or --resume would miss cases
    text = "__".join(f"{name}={_format_value(values[name])}" for name in sorted(values))
    text = text.replace("[", "_").replace("]", "")
    text = re.sub(r"[^A-Za-z0-9._=+-]", "_", text)
    if len(text) > 180:  # file systems stop at 255 bytes; keep a readable head and make it unique
        text = text[:160] + "-" + hashlib.sha1(text.encode()).hexdigest()[:12]
    return text


def _set_path(data: dict, target: _Target, value: float | int) -> None:
    if target.name == "gearbox.number_of_planets":
        data["gearbox"].pop("planet_angles", None)
        data["gearbox"]["number_of_planets"] = value
        return
    node: Any = data
    for depth, (key, index) in enumerate(target.parts):
        last = depth == len(target.parts) - 1
        if last and index is None:
            node[key] = value
        elif last:
            node[key][index] = value
        else:
            node = node[key] if index is None else node[key][index]


def check_load(params: DrivetrainParameters, protocol: RunProtocol) -> None:
    """Refuse a load level the generator cannot carry: the static generator torque
    load × T_rated (the carrier drive load × :func:`~coupling.describe.rated_carrier_torque` through the
    stage) must stay below the generating pull-out torque of the equivalent circuit
    (:func:`electrical.steady_state.pull_out_torque`), or the run has no steady state to start from."""
    from electrical.steady_state import pull_out_torque
    from mbs_models.validation import quantity

    from .describe import rated_carrier_torque
    if protocol.load <= 0.0:
        return
    rated = params.generator.rated_torque
    t_max, s_max = pull_out_torque(params.generator, params.grid, generating=True)
    torque = protocol.load * rated
    if torque >= abs(t_max):
        raise ParameterError("load", protocol.load,
                             f"{protocol.load:g} × rated {quantity(rated, 'N·m')} = {quantity(torque, 'N·m')} at the "
                             f"generator (carrier drive {quantity(protocol.load * rated_carrier_torque(params), 'N·m')}) "
                             f"is beyond the generator's generating pull-out torque {quantity(abs(t_max), 'N·m')} "
                             f"(at slip {s_max:.4g}): no steady state exists (largest load "
                             f"{abs(t_max) / rated:.4g})")


def plan_sweep(params: DrivetrainParameters, variations: VariationsLike, protocol: RunProtocol | None = None,
               outputs: str = "full", keep_series: bool = False) -> list[SweepPoint]:
    """The grid points of a sweep, in grid order, each with its case built and checked (or its error):
    the configuration layer's checks, the protocol's, the load against the generator's pull-out
    torque (:func:`check_load`) and every check the run makes before its solve
    (:func:`coupling.preflight.check_run`: waveform, faults, sampling rate, time step at the start's speed).

    Nothing runs: use it to see a grid before spending time on it.
    """
    protocol = protocol or RunProtocol()
    if outputs not in OUTPUT_MODES:
        raise ParameterError("--outputs", outputs, "must be one of " + ", ".join(OUTPUT_MODES))
    checked = parse_variations(variations, params)
    targets = {v.name: _resolve(v.name, params, v.source) for v in checked}
    base = tomllib.loads(dump_config(params))
    points: list[SweepPoint] = []
    for combination in itertools.product(*(v.values for v in checked)):
        values = {v.name: value for v, value in zip(checked, combination)}
        name = case_name(values)
        try:
            data = copy.deepcopy(base)
            protocol_changes: dict[str, Any] = {}
            for v_name, value in values.items():
                target = targets[v_name]
                if target.protocol:
                    protocol_changes[v_name] = value
                else:
                    _set_path(data, target, value)
            case_params = from_dict(data) if len(protocol_changes) < len(values) else params
            case_protocol = dataclasses.replace(protocol, **protocol_changes)
            check_load(case_params, case_protocol)
            check_run(case_params, case_protocol)  # every refusal the run would make before its solve
        except ParameterError as error:
            points.append(SweepPoint(name, values, None, str(error)))
            continue
        _check_reproducible(case_params)
        case = SweepCase(name, case_params, case_protocol, tuple(values.items()),
                         fingerprint(case_params, case_protocol), outputs, keep_series)
        points.append(SweepPoint(name, values, case))
    names = [p.name for p in points]
    if len(set(names)) != len(names):  # pragma: no cover - values are distinct, so names are
        raise ParameterError("--vary", names, "two grid points got the same case name")
    return points


def _check_reproducible(params: DrivetrainParameters) -> None:
    """Refuse turbulent wind without a seed: each case would draw its own wind and could not be rerun
    (or resumed) to the same result."""
    drive = params.drive
    if drive is not None and drive.type == "wind_rotor" and drive.wind.kind == "turbulent" and drive.wind.seed is None:
        raise ParameterError("drive.wind.seed", None, "a sweep with turbulent wind needs a seed (--seed N, or "
                                                      "drive.wind.seed): without one its cases are not reproducible")


# ------------------------------------------------------------------------------------------ one case
def run_sweep_case(case: SweepCase, out: str, write_outputs: bool = True) -> CaseOutcome:
    """Run one sweep case in a worker and write its directory ``out/<case.name>``, marker last
    (:mod:`coupling.case_store`).

    The ``runner`` of :func:`coupling.study.run_cases`. ``case.outputs`` says what to write
    (``write_outputs=False`` keeps only lines.csv). Never raises for a failing run (it is recorded), only
    when the directory cannot be written.
    """
    from .outputs import PLOT_SERIES, write_run_outputs
    directory = Path(out) / case.name
    start_case(directory)
    write_text(directory / PARAMETERS_FILE, dump_config(case.params))
    series = None if case.keep_series else PLOT_SERIES

    def write(result, where: Path) -> None:
        if case.outputs == "full" and write_outputs:
            write_run_outputs(result, where, case.params, series=series)
            return
        if case.outputs == "data":
            result.save(where / "run.npz", series=series)
        result.lines_to_csv(where / "lines.csv")

    outcome = run_case(case.name, directory, case.params, case.protocol, write)
    finish_case(directory, case.name, dict(case.values), case.fingerprint, outcome.ok, outcome.error,
                outcome.summary)
    return outcome


# ------------------------------------------------------------------------------------------ the sweep
def _import_distributed(address: str):
    try:
        import distributed
    except ImportError:
        raise ParameterError("--scheduler", address, "running on a Dask cluster needs dask.distributed, which "
                                                     f"is not installed: {INSTALL_HINT}") from None
    return distributed


def _connect(address: str) -> Any:
    """A ``dask.distributed.Client`` connected to the scheduler at ``address``."""
    distributed = _import_distributed(address)
    try:
        return distributed.Client(address)
    except (OSError, TimeoutError, ValueError, TypeError) as error:
        raise ParameterError("--scheduler", address, f"cannot connect to the Dask scheduler: {error}") from None


def _worker_check(probe: str) -> str:
    """Runs on each Dask worker: '' if it sees the output directory, else why not."""
    return "" if os.path.exists(probe) else f"does not see {probe}"


def _check_cluster(client: Any, out: Path) -> None:
    """Refuse a cluster whose workers cannot import gearsig or do not see ``out`` (they write there)."""
    probe = out / f".gearsig_sweep_probe_{os.getpid()}"
    probe.write_text("")
    try:
        try:
            answers = client.run(_worker_check, str(probe))
        except Exception as error:
            raise ParameterError("--scheduler", str(getattr(getattr(client, "scheduler", None), "address", client)),
                                 f"the Dask workers cannot run gearsig ({type(error).__name__}: {error}); "
                                 f"install gearsig on every worker") from None
    finally:
        probe.unlink(missing_ok=True)
    blind = {worker: why for worker, why in answers.items() if why}
    if blind:
        raise ParameterError("--out", str(out), "is not visible to the Dask workers at the same path ("
                             + "; ".join(f"{w} {why}" for w, why in blind.items()) + "): they write each "
                             "case's files there, so it must be on a file system they share with this machine")


def sweep(params: DrivetrainParameters, variations: VariationsLike, *, out: str | os.PathLike,
          protocol: RunProtocol | None = None, workers: int | None = None, client: Any = None,
          resume: bool = False, outputs: str = "full",
          on_done: Callable[[CaseOutcome, int, int], None] | None = None, keep_series: bool = False,
          overwrite: bool = False) -> SweepResult:
    """Run a parameter sweep and write it into ``out`` (layout in the module doc); returns its result.

    params : the drive train every case starts from
    variations : what to vary (see :func:`parse_variations`): ``{"load": "0.2:1:0.2"}`` or
        ``["load=0.2:1:0.2", "generator.rotor_resistance=0.15:0.19:0.02"]``; several make a grid
    protocol : the base run protocol (protocol fields in ``variations`` replace its values)
    workers : local worker processes (default: the available CPUs, :func:`coupling.study.default_workers`,
        at most one per case to run; 1 runs in this process); not with ``client``
    client : a ``dask.distributed.Client`` (or a scheduler address ``"tcp://HOST:PORT"``, connected and
        closed here): the cases run on its cluster. Its workers need gearsig installed and must see
        ``out`` at the same path (checked before anything runs)
    resume : keep the cases that an earlier sweep into ``out`` finished (ok, same inputs); run the rest.
        The earlier sweep must have the same base parameters, protocol and outputs, and its grid must be
        part of this one (a resume may add values, never drop or change cases)
    overwrite : replace a sweep already in ``out`` (its cases/, summary.csv and sweep.json are deleted);
        without it (and without ``resume``) a sweep already there is refused, and so is a ``resume`` whose
        inputs differ (:func:`check_existing_sweep`)
    outputs : per case, 'full' (run.npz, lines.csv and the plots, as ``gearsig run``), 'data' (run.npz
        and lines.csv) or 'lines' (lines.csv only: a few kB per case)
    keep_series : run.npz keeps every series; by default only those the plots are made from
        (:data:`coupling.outputs.PLOT_SERIES`: T_em and the stator currents, 0.9 MB per recorded second
        at 25 kHz instead of 3.8 MB)
    on_done : called in this process as ``on_done(outcome, done, total)`` when each case to run ends

    An impossible case (it cannot be built, or its run fails) is recorded as failed; the sweep goes on.
    ``out/summary.csv`` is written at the end. Raises ParameterError for bad variations or options, and
    when ``resume`` finds a finished case that was made from other parameters or protocol.
    """
    protocol = protocol or RunProtocol()
    if client is not None and workers is not None:
        raise ParameterError("--workers", workers, "the cluster's workers run the cases: give workers (a local "
                                                   "pool) or a Dask client/scheduler, not both")
    if client is None and workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                                   or workers < 1):
        raise ParameterError("--workers", workers, "must be an integer >= 1")
    if resume and overwrite:
        raise ParameterError("--overwrite", True, "replaces the sweep in --out, --resume continues it: give one")
    checked = parse_variations(variations, params)
    points = plan_sweep(params, checked, protocol, outputs, keep_series)
    out = Path(out).resolve()  # Dask workers have their own working directory
    manifest = sweep_manifest(params, checked, protocol, outputs, keep_series, points)
    check_existing_sweep(out, manifest, resume=resume, overwrite=overwrite)
    cases_dir = out / CASES_DIR
    kept = finished_cases(points, cases_dir) if resume else {}
    to_run = [p.case for p in points if p.case is not None and p.name not in kept]
    if workers is None and client is None:  # as gearsig paper: every available CPU, at most one per case
        workers = max(1, min(default_workers(), len(to_run)))
    if client is None:  # a cluster's workers have their own memory
        from .study import check_pool_memory
        check_pool_memory(to_run, workers)
    cases_dir.mkdir(parents=True, exist_ok=True)
    own_client = None
    if isinstance(client, str):
        own_client = client = _connect(client)
    try:
        # every refusal comes before anything is written: a bad scheduler or --out leaves DIR as it was
        if client is not None:
            _check_cluster(client, cases_dir)
        elif workers > 1 and to_run:
            from . import run as _  # noqa: F401  (imported once here, the forked workers inherit it: ~2 s each)
        if overwrite:
            _remove_sweep(out)
            cases_dir.mkdir(parents=True, exist_ok=True)
        write_json(out / MANIFEST, manifest)
        outcomes: dict[str, CaseOutcome] = dict(kept)
        for point in points:
            if point.case is None:
                directory = cases_dir / point.name
                start_case(directory)
                finish_case(directory, point.name, point.values, "", False, point.error, {})
                outcomes[point.name] = CaseOutcome(point.name, False, error=point.error, directory=str(directory))
        interrupted: BatchInterrupted | None = None
        try:
            ran = run_cases(to_run, cases_dir, workers=workers, on_done=on_done, client=client,
                            runner=run_sweep_case)
        except BatchInterrupted as error:  # SIGINT/SIGTERM: record what there is, then stop
            interrupted, ran = error, error.outcomes
    finally:
        if own_client is not None:
            own_client.close()
    by_case = {c.name: c for c in to_run}
    for outcome in ran:
        if not outcome.directory:  # the worker died before the case could write anything
            outcome.directory = str(cases_dir / outcome.name)
        if outcome.status == "interrupted":  # the worker is gone: its case says so (--resume reruns it)
            case = by_case[outcome.name]
            finish_case(Path(outcome.directory), case.name, dict(case.values), case.fingerprint, False, outcome.error,
                    {}, status="interrupted")
        outcomes[outcome.name] = outcome
    result = SweepResult(out, checked, points, [outcomes[p.name] for p in points],
                         executed=[c.name for c in to_run],
                         resumed=[p.name for p in points if p.name in kept])
    result.to_csv()
    if interrupted is not None:
        raise interrupted
    return result


def _existing_cases(out: Path) -> dict[str, str]:
    """{case name: status} of the case directories in ``out/cases`` ('running or lost' without a marker)."""
    cases: dict[str, str] = {}
    try:
        directories = sorted(d for d in (out / CASES_DIR).iterdir() if d.is_dir())
    except OSError:
        return cases
    for directory in directories:
        marker = read_case_marker(directory)
        cases[directory.name] = (marker or {}).get("status", "running or lost")
    return cases


def _what_is_there(out: Path, old: dict | None, cases: dict[str, str]) -> str:
    """A few words on the sweep already in ``out``: its cases by status, what it varied, when."""
    counts: dict[str, int] = {}
    for status in cases.values():
        counts[status] = counts.get(status, 0) + 1
    text = f"holds a sweep of {len(cases)} case(s)"
    if counts:
        text += " (" + ", ".join(f"{n} {status}" for status, n in sorted(counts.items())) + ")"
    if old is not None:
        names = [v.get("source") or v.get("name") for v in old.get("variations", [])]
        if names:
            text += " varying " + ", ".join(str(n) for n in names)
        try:
            text += time.strftime(" (made %Y-%m-%d %H:%M)", time.localtime((out / MANIFEST).stat().st_mtime))
        except OSError:
            pass
    return text


def _differences(old: dict, new: dict) -> list[str]:
    """What differs between two sweep manifests: base parameters, protocol fields, outputs, cases dropped."""
    import difflib

    from .config import loads_config

    def physics(text: str) -> list[str]:  # the TOML lines a run's numbers depend on (no provenance)
        p = loads_config(text, source="sweep.json parameters")
        return dump_config(dataclasses.replace(p, name="", citation="", assumed=(), notes=())).splitlines()
    found: list[str] = []
    try:
        before, now = physics(old.get("parameters_toml", "")), physics(new["parameters_toml"])
    except ParameterError:
        before, now = ["(the old ones no longer read)"], []
    if before != now:
        changed = [l for l in difflib.unified_diff(before, now, lineterm="", n=0)
                   if l[:1] in "+-" and not l.startswith(("+++", "---"))]
        found.append("the base parameters (" + "; ".join(changed[:4]) + ")")
    old_protocol = json.loads(json.dumps(old.get("protocol", {}), default=json_default))
    new_protocol = json.loads(json.dumps(new["protocol"], default=json_default))
    for key in sorted(set(old_protocol) | set(new_protocol)):
        if old_protocol.get(key) != new_protocol.get(key):
            found.append(f"protocol {key} {old_protocol.get(key)!r} -> {new_protocol.get(key)!r}")
    for key in ("outputs", "keep_series"):
        if old.get(key, new[key] if key == "keep_series" else None) != new[key]:
            found.append(f"{key} {old.get(key)!r} -> {new[key]!r}")
    dropped = [name for name in old.get("cases", []) if name not in set(new["cases"])]
    if dropped:
        found.append(f"{len(dropped)} of its case(s) are not in the new grid (e.g. {dropped[0]})")
    return found


def sweep_manifest(params: DrivetrainParameters, checked: list[Variation], protocol: RunProtocol, outputs: str,
                   keep_series: bool, points: list[SweepPoint]) -> dict:
    """What ``sweep.json`` records of a sweep (and :func:`check_existing_sweep` compares with an earlier one)."""
    return {"parameters_toml": dump_config(params), "protocol": dataclasses.asdict(protocol),
            "variations": [dataclasses.asdict(v) for v in checked], "outputs": outputs,
            "keep_series": keep_series, "cases": [p.name for p in points]}


def check_existing_sweep(out: Path, manifest: dict, *, resume: bool, overwrite: bool) -> None:
    """Refuse to write a sweep into ``out`` where one is already, unless asked.

    Without ``resume`` or ``overwrite``, a directory that holds a sweep (``sweep.json``, ``summary.csv`` or
    case directories) is refused: a new sweep would rewrite its summary with only the new cases. With
    ``resume`` the old sweep must have been made from the same base parameters, protocol and outputs, and
    its cases must all be in the new grid (``manifest``, as :func:`sweep` writes it): otherwise cases of two
    protocols would mix in ``cases/`` and the summary would lose rows. Each refusal says what is there."""
    if overwrite:
        return
    cases = _existing_cases(out)
    old = None
    if (out / MANIFEST).exists():
        try:
            old = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = {}
    if old is None and not cases and not (out / SUMMARY_CSV).exists():
        return  # nothing of a sweep here
    there = _what_is_there(out, old, cases)
    if not resume:
        raise ParameterError("--out", str(out), f"{there}: give --resume to continue it (run only what is missing), "
                                                f"--overwrite to replace it, or another --out")
    if not old:
        raise ParameterError("--resume", str(out), f"{there} but no readable {MANIFEST}: what it was made from is "
                                                   f"unknown; give --overwrite to replace it, or another --out")
    differences = _differences(old, manifest)
    if differences:
        raise ParameterError("--resume", str(out), f"{there}, made with other parameters or another protocol or "
                                                   f"grid than this sweep: " + "; ".join(differences)
                             + ". Resume with the same options (a resume may add values to the grid), give "
                               "--overwrite to replace it, or sweep into another --out")


def _remove_sweep(out: Path) -> None:
    """Delete what a sweep wrote into ``out`` (its cases/, summary.csv and sweep.json), nothing else."""
    import shutil
    shutil.rmtree(out / CASES_DIR, ignore_errors=True)
    for name in (SUMMARY_CSV, MANIFEST):
        (out / name).unlink(missing_ok=True)


def finished_cases(points: list[SweepPoint], cases_dir: Path) -> dict[str, CaseOutcome]:
    """The cases an earlier sweep finished with the same inputs; refuses a case made from other ones."""
    kept: dict[str, CaseOutcome] = {}
    for point in points:
        if point.case is None:
            continue
        directory = cases_dir / point.name
        marker = read_case_marker(directory)
        if marker is None or marker.get("status") != "ok":
            continue
        if marker.get("fingerprint") != point.case.fingerprint:
            raise ParameterError("--resume", str(directory),
                                 "this finished case was run with other parameters or another protocol than the "
                                 "sweep asks for now; resume with the same --preset/--config and protocol options, "
                                 "or sweep into a new --out")
        kept[point.name] = CaseOutcome(point.name, True, marker.get("summary", {}), directory=str(directory))
    return kept


class _CallableModule(types.ModuleType):
    """``coupling.sweep`` is both this module and the function: importing the submodule makes the package
    attribute ``coupling.sweep`` the module, so the module calls :func:`sweep` (``coupling.sweep(params,
    {...}, out=...)`` and ``coupling.sweep.sweep(...)`` are the same)."""

    def __call__(self, *args, **kwargs) -> SweepResult:
        return sweep(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
