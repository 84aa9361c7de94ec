"""Command-line texts: --version, help texts, describe's placeholders and unit spelling, the
public API in one light import."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

from coupling.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent


def _help(*argv) -> str:
    with pytest.raises(SystemExit):
        main([*argv, "--help"])


def test_version_is_the_package_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    printed = capsys.readouterr().out.strip()
    version = re.search(r'^version\s*=\s*"([^"]+)"', (ROOT / "pyproject.toml").read_text(), re.M).group(1)
    assert printed == f"gearsig {version}"
    import coupling
    from coupling import run
    assert coupling.__version__ == version and run.__version__ == version


def test_help_texts(capsys):
    parser = build_parser()
    sub = parser._subparsers._group_actions[0].choices
    paper = sub["paper"].format_help()
    assert "%%" not in paper and "100 %" in paper
    assert "--preset" in paper and "--config" in paper and "default paper_results" in paper
    run_help = sub["run"].format_help()
    solver = run_help[run_help.index("--solver {"):]
    assert "generalized_alpha" in solver and "time integrator" in solver
    assert re.search(r"--current-order CURRENT_ORDER\s+highest order.*\(default 1\)", run_help, re.S)
    # the profiles' agreement the help quotes is the README table's (its "reference profile" column)
    quoted = float(re.search(r"agree\s+within\s+([0-9.]+)\s+dB", " ".join(run_help.split())).group(1))
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    header = next(line for line in readme.splitlines() if line.startswith("| signal | line |"))
    column = [c.strip() for c in header.strip("|").split("|")].index("reference profile (Δ dB)")
    rows = [line for line in readme.splitlines() if line.startswith(("| T_em |", "| i_sa |"))]
    table = [abs(float(r.strip("|").split("|")[column].replace("−", "-"))) for r in rows]
    # (0.02 dB: the fast profile's fluxes ride in the kernel, 0.011 dB from the reference path's table)
    assert len(table) == 11 and max(table) <= quoted <= 0.02
    for name in sub:
        text = sub[name].format_help()
        assert "0.05 dB" not in text and "SPEC" + ".md" not in text, name  # the internal spec is not shipped


def test_describe_has_no_placeholders_and_one_unit_spelling(capsys):
    for argv in (["describe"], ["describe", "--config", str(ROOT / "examples" / "planar_bearings.toml")]):
        assert main(argv) == 0
        text = capsys.readouterr().out
        assert "(derived; see below)" not in text
        for spelling in ("N*", "N s/m", "kg m^2", " N m ", " N m\n", "N m s"):
            assert spelling not in text, spelling
        assert "N·s/m" in text and "N·m" in text and "kg·m²" in text


def test_import_coupling_is_light_and_gives_the_api():
    code = ("import sys, coupling; assert 'exudyn' not in sys.modules and 'scipy' not in sys.modules; "
            "p = coupling.get_preset('daneshi_far_2012'); coupling.RunProtocol(load=0.5); "
            "assert 'exudyn' not in sys.modules; "
            "assert all(callable(getattr(coupling, n)) for n in ('load_config', 'run_drivetrain', 'sweep')); "
            "assert coupling.RunResult.__name__ == 'RunResult'; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "ok", out.stderr


def test_run_prints_its_line_table_and_warns_of_unresolved_lines(tmp_path, capsys):
    # 0.05 s record: 20 Hz bins, f_sg and f_p (1.5 Hz apart) cannot both be reported
    assert main(["run", "--record", "0.05", "--settle", "0.02", "--out", str(tmp_path), "--quiet",
                 "--no-figures"]) == 0  # the printed table, the warning and lines.csv are the subject
    captured = capsys.readouterr()
    rows = {line.split()[1]: line for line in captured.out.splitlines() if line.startswith(("T_em ", "i_sa "))}
    assert set(rows) >= {"f_sg", "f_p", "f_m", "2f_m", "3f_m", "fs-f_sg", "fs+f_m"}
    assert "unresolved" in rows["f_sg"] and "unresolved" in rows["f_p"] and "unresolved" not in rows["f_m"]
    assert "dB re 26 N·m" in captured.out and "dB re largest line (50 Hz fundamental)" in captured.out
    assert "warning" in captured.err and "torque f_sg" in captured.err and "resolved: false" in captured.err
    import csv
    with open(tmp_path / "lines.csv", newline="") as handle:
        csv_rows = {(r["signal"], r["name"]): r for r in csv.DictReader(handle)}
    assert csv_rows[("torque", "f_sg")]["resolved"] == "false" and csv_rows[("torque", "f_m")]["resolved"] == "true"


def test_the_run_path_imports_no_scipy():
    """A run needs numpy and Exudyn, not scipy (0.6 s of imports): coupling.run, the drive train and the
    drives import it only where a function needs it (a rotor's operating point, MATLAB export)."""
    import subprocess
    import sys
    code = "import sys, coupling.run; bad = [m for m in sys.modules if m.startswith('scipy')]; assert not bad, bad"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-1500:]
