"""What a sweep left (:class:`SweepResult`): its grid points and outcomes, the summary table (one row per case:
status, mean speeds and torque, each line's level and floor distance) and the report of what failed."""
from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .case_store import write_text
from .study import CaseOutcome
from .variations import Variation

if TYPE_CHECKING:
    from .sweep import SweepPoint

SUMMARY_CSV = "summary.csv"

BASE_COLUMNS = ("case", "status", "error", "mean_speed_sun_rpm", "mean_speed_carrier_rpm", "mean_torque_Nm",
                "wall_s")


LINE_QUANTITIES = ("level_db", "above_floor_db", "resolved", "detected")


def _line_quantity(line: dict, quantity: str):
    """One line's value for a summary column; ``detected`` is recomputed for summaries written before it
    was kept (a finished case kept by --resume)."""
    if quantity == "detected" and "detected" not in line:
        from .spectra import DETECTION_DB
        return bool(line["above_floor_db"] >= DETECTION_DB)
    if quantity == "resolved":
        return bool(line.get("resolved", True))
    return line[quantity]


@dataclass
class SweepResult:
    """What a sweep left.

    out : the output directory;  variations : what was varied
    points : the grid points in grid order (values and the case or its build error)
    outcomes : one :class:`~coupling.study.CaseOutcome` per point, same order (failed ones carry the error)
    executed : names of the cases run by this call;  resumed : names kept from an earlier call (--resume)
    """

    out: Path
    variations: list[Variation]
    points: list[SweepPoint]
    outcomes: list[CaseOutcome]
    executed: list[str] = field(default_factory=list)
    resumed: list[str] = field(default_factory=list)

    @property
    def failed(self) -> list[CaseOutcome]:
        """The outcomes of the cases that failed (their ``error`` says why)."""
        return [o for o in self.outcomes if not o.ok]

    @property
    def ok(self) -> bool:
        """True when every case ran."""
        return not self.failed

    @property
    def line_columns(self) -> list[str]:
        """``SIGNAL:LINE:level_db``, ``SIGNAL:LINE:above_floor_db``, ``SIGNAL:LINE:resolved`` and
        ``SIGNAL:LINE:detected`` (true/false: :func:`coupling.results.line_record`) of every line any case
        found; a level with resolved false may belong to a neighbouring line."""
        names: list[str] = []
        for o in self.outcomes:
            for line in o.summary.get("lines", []):
                for quantity in LINE_QUANTITIES:
                    column = f"{line['signal']}:{line['name']}:{quantity}"
                    if column not in names:
                        names.append(column)
        return names

    @property
    def columns(self) -> list[str]:
        """The summary table's columns: case, the varied names, status, error, mean speeds [rpm] and
        torque [N·m], wall time [s], then the line columns (levels in dB)."""
        return ["case", *(v.name for v in self.variations), *BASE_COLUMNS[1:], *self.run_columns, *self.line_columns]

    @property
    def run_columns(self) -> list[str]:
        """The run summary's wind keys that some case has (a rotor drive: mean wind, rotor speed, λ, C_p) and
        the speed spread [% of the mean sun speed]."""
        from .run import WIND_SUMMARY_KEYS
        return [k for k in WIND_SUMMARY_KEYS if any(k in o.summary for o in self.outcomes)]

    @property
    def rows(self) -> list[dict[str, Any]]:
        """One dict per case (keys: :attr:`columns`; None where a failed case has no number)."""
        line_columns = self.line_columns
        table = []
        for point, outcome in zip(self.points, self.outcomes):
            s = outcome.summary
            row: dict[str, Any] = {"case": point.name, **point.values, "status": outcome.status,
                                   "error": outcome.error.strip().splitlines()[0] if outcome.error.strip() else "",
                                   "mean_speed_sun_rpm": s.get("mean_speed_sun_rpm"),
                                   "mean_speed_carrier_rpm": s.get("mean_speed_carrier_rpm"),
                                   "mean_torque_Nm": s.get("mean_torque_Nm"), "wall_s": s.get("wall_s")}
            row.update({k: s.get(k) for k in self.run_columns})
            row.update(dict.fromkeys(line_columns))
            for line in s.get("lines", []):
                for quantity in LINE_QUANTITIES:
                    row[f"{line['signal']}:{line['name']}:{quantity}"] = _line_quantity(line, quantity)
            table.append(row)
        return table

    def column(self, name: str) -> list[Any]:
        """One column of :attr:`rows` (e.g. ``"load"``, ``"torque:f_m:level_db"``), in grid order."""
        if name not in self.columns:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.columns)}")
        return [row[name] for row in self.rows]

    def csv_text(self) -> str:
        """The summary table as CSV text (numbers at full precision, empty where there is none)."""
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=self.columns, lineterminator="\n")
        writer.writeheader()
        for row in self.rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else v)
                             for k, v in row.items()})
        return buffer.getvalue()

    def to_csv(self, path: str | os.PathLike | None = None) -> Path:
        """Write the summary table (atomically) to ``path`` (default ``out/summary.csv``)."""
        return write_text(Path(path) if path is not None else self.out / SUMMARY_CSV, self.csv_text())

    def report(self) -> str:
        """A few lines for a terminal: counts, and each failed case with the first line of its error."""
        stopped = [o for o in self.outcomes if o.status in ("interrupted", "not_run")]
        failed = [o for o in self.outcomes if o.status == "failed"]
        counts = (f"{len(self.outcomes)} case(s): {len(self.outcomes) - len(self.failed)} ok, {len(failed)} "
                  f"failed; {len(self.executed)} run now, {len(self.resumed)} kept from before (--resume)")
        if stopped:
            counts += (f"; interrupted: {sum(o.status == 'interrupted' for o in stopped)} case(s) stopped while "
                       f"running, {sum(o.status == 'not_run' for o in stopped)} not started (--resume runs them)")
        lines = [counts]
        for o in failed:
            first = o.error.strip().splitlines()[0] if o.error.strip() else "(no error text)"
            lines.append(f"  FAILED {o.name}: {first}")
        return "\n".join(lines)
