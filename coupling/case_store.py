"""One case of a batch (a sweep's grid point, one of the paper's runs) in its own directory: started, run,
written, and marked as over by its ``summary.json``, written last and atomically. A directory without that
marker holds a case that has not ended; ``--resume`` keeps a case whose marker says ok and whose fingerprint
(what its numbers depend on) is unchanged.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Mapping

from mbs_models.validation import ParameterError

from .results import write_atomically
from .study import CaseOutcome

MARKER = "summary.json"
ERROR_FILE = "error.txt"


def fingerprint(params, protocol) -> str:
    """A hash of everything a run's numbers depend on: the parameters (as TOML) and the protocol."""
    from .config import dump_config
    # provenance is left out: the same drive train read from a renamed file is the same case
    physics = dataclasses.replace(params, name="", citation="", assumed=(), notes=())
    text = dump_config(physics) + json.dumps(dataclasses.asdict(protocol), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` whole or not at all."""
    return write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_json(path: Path, obj: Any) -> Path:
    """Write ``obj`` as JSON (numpy scalars as numbers) to ``path`` whole or not at all."""
    return write_text(path, json.dumps(obj, indent=1, default=json_default) + "\n")


def json_default(obj: Any):
    """json.dumps's ``default``: numpy scalars as Python numbers."""
    if hasattr(obj, "item"):  # numpy scalars
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def start_case(directory: Path) -> None:
    """Make (or touch) the case's directory and remove a marker and error file left by an earlier batch."""
    # a stale marker must never vouch for outputs that are about to be rewritten
    directory.mkdir(parents=True, exist_ok=True)
    os.utime(directory)  # the parent of a pool tells a case begun in this batch by it (interrupts)
    for stale in (MARKER, ERROR_FILE):
        (directory / stale).unlink(missing_ok=True)


def finish_case(directory: Path, name: str, values: Mapping[str, Any], case_fingerprint: str, ok: bool, error: str,
                summary: dict, status: str = "") -> None:
    """Write a case's error file and, last, its marker: from then on the case is over (status 'ok',
    'failed' or 'interrupted'; only 'ok' is kept by --resume)."""
    if not ok:
        write_text(directory / ERROR_FILE, error.rstrip() + "\n")
    status = status or ("ok" if ok else "failed")
    write_json(directory / MARKER, {"name": name, "status": status, "values": dict(values),
                                    "fingerprint": case_fingerprint, "error": error, "summary": summary,
                                    "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")})


def read_case_marker(directory: str | os.PathLike) -> dict | None:
    """A case directory's ``summary.json`` as a dict, or None if the case has not ended (or the file is
    unreadable)."""
    try:
        return json.loads((Path(directory) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def run_case(name: str, directory: Path, params, protocol, write: Callable[[Any, Path], None]) -> CaseOutcome:
    """Run ``params`` under ``protocol`` (:func:`coupling.run.run_drivetrain`), let ``write(result, directory)``
    write its files, and return the outcome with the run's ``--json`` summary plus its characteristic
    frequencies and protocol. Never raises for a failing run: bad input and divergence are recorded with their
    message, anything else with its traceback (a batch keeps going; the case says what broke)."""
    from .run import RunDiverged, run_drivetrain, run_summary
    try:
        result = run_drivetrain(params, protocol)
        write(result, directory)
        summary = run_summary(result)
        summary["characteristic_frequencies_hz"] = result.metadata["characteristic_frequencies_hz"]
        summary["protocol"] = result.metadata["protocol"]
        return CaseOutcome(name, True, summary, directory=str(directory))
    except (ParameterError, RunDiverged) as error:
        return CaseOutcome(name, False, error=str(error), directory=str(directory))
    except Exception as error:
        return CaseOutcome(name, False, error=f"{type(error).__name__}: {error}\n{traceback.format_exc()}",
                           directory=str(directory))
