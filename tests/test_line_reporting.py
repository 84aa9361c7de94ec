"""Lines that cannot be read are not reported as data: an unresolved line prints no level, JSON lines say
whether they were detected (as the text table does), a sweep's summary.csv has resolved and detected columns,
and lines that are one frequency under two names are said to coincide (no longer record separates them)."""
import csv
import json

import pytest

from coupling.cli import main
from coupling.commands.run import coinciding_lines, unresolved_warnings
from coupling.protocol import RunProtocol
from coupling.spectra import DETECTION_DB, Line

SHORT = ["--settle", "0.02", "--record", "0.05", "--resolution", "20"]


@pytest.fixture(scope="module")
def short_outputs(tmp_path_factory):
    """(text stdout, stderr, JSON summary) of the paper's case on a 0.05 s record (20 Hz bins: the rotation
    lines and their current sidebands are unresolved). The JSON is what ``--json`` prints for the same run
    (run_summary of its result, through JSON)."""
    import contextlib
    import io

    from coupling.results import RunResult
    from coupling.run import run_summary
    out = tmp_path_factory.mktemp("lines")
    text, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(text), contextlib.redirect_stderr(err):
        assert main(["run", *SHORT, "--out", str(out / "text"), "--no-figures"]) == 0  # the table is the subject
    summary = json.loads(json.dumps(run_summary(RunResult.load(out / "text" / "run.npz"))))
    return text.getvalue(), err.getvalue(), summary, out


def test_an_unresolved_line_prints_no_level(short_outputs):
    text, err, summary, _ = short_outputs
    unresolved = [l for l in summary["lines"] if not l["resolved"]]
    assert {l["name"] for l in unresolved} >= {"f_sg", "f_p", "fs-f_sg", "fs+f_sg"}
    rows = {tuple(r.split()[:2]): r for r in text.splitlines()[2:-1]}
    for line in summary["lines"]:
        row = rows[("T_em" if line["signal"] == "torque" else "i_sa", line["name"])]
        if line["resolved"]:
            assert f"{line['level_db']:.2f}" in row
        else:  # no number at all: "-0.00 dB" for fs-f_sg was the 50 Hz supply's bin
            assert row.split()[2:] == ["—", "—", "—", "unresolved"], row
    assert "the table shows no level for them" in err


def test_json_lines_say_whether_they_were_detected(short_outputs):
    text, _, summary, out = short_outputs
    for line in summary["lines"]:
        assert line["detected"] is (line["above_floor_db"] >= DETECTION_DB)
    not_detected = {l["name"] for l in summary["lines"] if l["resolved"] and not l["detected"]}
    assert not_detected  # fs±f_m sit near their floor on so short a record
    for row in text.splitlines():
        if row.split()[1:2] and row.split()[1] in not_detected:
            assert "not detected" in row
    with open(out / "text" / "lines.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["name"]: r["detected"] for r in rows} == {l["name"]: str(l["detected"]).lower()
                                                      for l in summary["lines"]}


def test_sweep_summary_has_resolved_and_detected_columns(tmp_path):
    from coupling.presets import get_preset
    from coupling.sweep import sweep
    result = sweep(get_preset("daneshi_far_2012"), {"load": [1.0]}, out=tmp_path,
                   protocol=RunProtocol(settle_time=0.02, record_time=0.05, resolution=20.0), outputs="lines")
    with open(tmp_path / "summary.csv", newline="") as handle:
        row = next(csv.DictReader(handle))
    for line in result.outcomes[0].summary["lines"]:
        key = f"{line['signal']}:{line['name']}"
        assert row[f"{key}:resolved"] == str(line["resolved"]).lower()
        assert row[f"{key}:detected"] == str(line["above_floor_db"] >= DETECTION_DB).lower()
    assert row["torque:f_sg:resolved"] == "false" and row["torque:2f_m:resolved"] == "true"


def _line(name, hz, resolved=False):
    return Line("torque", name, hz, hz, -100.0, 30.0, resolved)


def test_lines_at_the_same_frequency_coincide():
    protocol = RunProtocol(settle_time=0.02, record_time=0.05, resolution=20.0)
    # the GRC chain's two names of its stage-2 pinion's rotation, as its run predicts them from two members
    same = [_line("s2.f_out", 7.826607775525618), _line("s2.f_pinf", 7.826527902232803), _line("s1.f_m", 300.0, True)]
    assert [sorted(l.name for l in g) for g in coinciding_lines(same)] == [["s2.f_out", "s2.f_pinf"]]
    warnings = unresolved_warnings(same, protocol)
    assert len(warnings) == 1 and "s2.f_pinf and s2.f_out coincide" in warnings[0]
    assert "lengthen --record" not in warnings[0]
    close = [_line("f_sg", 26.09), _line("f_p", 24.61)]  # 1.5 Hz apart: a 10 s record separates them
    assert coinciding_lines(close) == []
    warnings = unresolved_warnings(close, protocol)
    assert len(warnings) == 1 and "lengthen --record" in warnings[0] and "coincide" not in warnings[0]
