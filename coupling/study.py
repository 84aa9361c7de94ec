"""Batches of runs on a local process pool: the paper's cases, load studies, convergence checks.

Each case runs in its own process, writes its own outputs whole into its own directory as soon as it
ends, and returns a small summary (line table and metadata, not the time series). A case that fails is
recorded with its error; the others go on.
"""
from __future__ import annotations

import dataclasses
import os
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from mbs_models.validation import ParameterError

from .parameters import DrivetrainParameters
from .protocol import RunProtocol


@dataclass(frozen=True)
class Case:
    """One run of a batch: a name (its output directory), parameters and protocol."""

    name: str
    params: DrivetrainParameters
    protocol: RunProtocol


@dataclass
class CaseOutcome:
    """What a finished (or failed) case left: its summary, or its error."""

    name: str
    ok: bool
    summary: dict[str, Any] = field(default_factory=dict)
    error: str = ""
    directory: str = ""


def _run_case(case: Case, out: str, write_outputs: bool) -> CaseOutcome:
    # Runs in a worker process: everything it needs comes in the (picklable) case.
    from .outputs import write_run_outputs
    from .run import RunDiverged, run_drivetrain, run_summary
    directory = Path(out) / case.name
    try:
        result = run_drivetrain(case.params, case.protocol)
        if write_outputs:
            directory.mkdir(parents=True, exist_ok=True)
            write_run_outputs(result, directory, case.params)
        summary = run_summary(result)
        summary["characteristic_frequencies_hz"] = result.metadata["characteristic_frequencies_hz"]
        summary["protocol"] = result.metadata["protocol"]
        return CaseOutcome(case.name, True, summary, directory=str(directory))
    except (ParameterError, RunDiverged) as error:
        return CaseOutcome(case.name, False, error=str(error))
    except Exception as error:  # a batch keeps going; the case says what broke
        return CaseOutcome(case.name, False, error=f"{type(error).__name__}: {error}\n{traceback.format_exc()}")


def run_cases(cases: list[Case], out: str | os.PathLike, workers: int = 1, write_outputs: bool = True,
              on_done: Callable[[CaseOutcome, int, int], None] | None = None) -> list[CaseOutcome]:
    """Run ``cases`` on ``workers`` processes (1: in this process); returns outcomes in case order."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("--workers", workers, "must be an integer >= 1")
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise ParameterError("cases", names, "case names must be unique (each is an output directory)")
    outcomes: dict[str, CaseOutcome] = {}
    if workers == 1:
        for k, case in enumerate(cases):
            outcomes[case.name] = _run_case(case, str(out), write_outputs)
            if on_done:
                on_done(outcomes[case.name], k + 1, len(cases))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_run_case, case, str(out), write_outputs): case for case in cases}
            for k, future in enumerate(as_completed(futures)):
                case = futures[future]
                try:
                    outcome = future.result()
                except Exception as error:  # the worker process itself died
                    outcome = CaseOutcome(case.name, False, error=f"worker failed: {error}")
                outcomes[case.name] = outcome
                if on_done:
                    on_done(outcome, k + 1, len(cases))
    return [outcomes[c.name] for c in cases]


def with_protocol(protocol: RunProtocol, **changes) -> RunProtocol:
    return dataclasses.replace(protocol, **changes)
