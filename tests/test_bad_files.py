"""Files and streams that are not what a command expects: each is one clear line on stderr and exit status 2,
never a traceback (a non-UTF-8 or endless configuration, a binary or wider wind CSV, an unwritable figure,
damaged run.npz files, a closed stdout, relative paths in a configuration, an empty --out)."""
import pickle
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from coupling.cli import main
from coupling.config import load_config
from coupling.presets import get_preset
from mbs_models.validation import ParameterError

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["--settle", "0.02", "--record", "0.05", "--resolution", "20"]


def _cli(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _one_clear_line(err: str, *words: str) -> None:
    lines = [l for l in err.strip().splitlines() if l.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].startswith("gearsig ") and ": error: " in lines[0]
    for word in words:
        assert word in lines[0], lines[0]


def test_non_utf8_configuration_is_refused(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    code, _, err = _cli(["describe", "--config", str(path)], capsys)
    assert code == 2
    _one_clear_line(err, "--config", "not UTF-8", "0xe9", "line 1")


def test_configuration_is_read_with_a_size_limit(capsys):
    # /dev/zero never ends: read whole it is a MemoryError; with the limit it is refused at once
    code, _, err = _cli(["describe", "--config", "/dev/zero"], capsys)
    assert code == 2
    _one_clear_line(err, "/dev/zero", "larger than")


def test_binary_wind_file_is_refused(tmp_path, capsys):
    path = tmp_path / "wind.bin"
    path.write_bytes(bytes(range(256)) * 4)
    code, _, err = _cli(["run", "--preset", "wind_4kw", "--wind-file", str(path), *SHORT, "--quiet",
                         "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    _one_clear_line(err, "drive.wind.file", "not a text")


def test_wind_file_with_a_third_column_is_refused(tmp_path):
    from coupling.wind import read_wind_file
    path = tmp_path / "wind.csv"
    path.write_text("t,v,direction\n0,9,270\n1,10,275\n2,9.5,280\n")
    with pytest.raises(ParameterError) as error:
        read_wind_file(path)
    assert error.value.path == "drive.wind.file" and "row 2" in error.value.value
    assert "3 columns" in error.value.rule and "time [s], wind speed [m/s]" in error.value.rule
    path.write_text("t,v\n0,9\n1,10\n2,9.5\n")  # the same file in two columns is read
    t, v = read_wind_file(path)
    assert list(t) == [0.0, 1.0, 2.0] and list(v) == [9.0, 10.0, 9.5]


def test_power_coefficient_table_above_the_betz_limit_is_refused():
    from coupling.drives import BETZ_LIMIT, power_coefficient_table
    assert BETZ_LIMIT == pytest.approx(0.5926, abs=1e-4)
    ok = power_coefficient_table([(4, 0, 0.3), (8, 0, 0.48), (12, 0, 0.35)])
    assert float(ok(8.0)) == pytest.approx(0.48)
    with pytest.raises(ParameterError) as error:
        power_coefficient_table([(4, 0, 0.3), (8, 0, 0.61), (12, 0, 0.35)])
    assert "C_p = 0.61 at λ = 8" in error.value.value and "Betz limit 16/27" in error.value.rule


def test_machine_curve_into_an_unwritable_place(tmp_path, capsys):
    code, _, err = _cli(["machine-curve", "--out", str(tmp_path / "missing" / "curve.png")], capsys)
    assert code == 2
    _one_clear_line(err, "--out", "cannot be written")


@pytest.mark.parametrize("command", [["run", *SHORT], ["sweep", "--vary", "load=1", *SHORT], ["paper"],
                                     ["machine-curve"], ["compare", "a", "b"], ["compare", "--severity", "s"]])
def test_empty_out_is_refused(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = _cli([*command, "--out", ""], capsys)
    assert code == 2
    _one_clear_line(err, "--out", "empty")
    assert list(tmp_path.iterdir()) == []  # nothing written into the current directory


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("short_run")
    assert main(["run", *SHORT, "--out", str(out), "--quiet", "--json", "--no-figures"]) == 0  # run.npz is the subject
    return out


def _damaged(tmp_path: Path, short_run: Path) -> dict[str, Path]:
    good = (short_run / "run.npz").read_bytes()
    files = {}
    for name, content in (("truncated", good[: len(good) // 2]), ("corrupted", b"PK\x03\x04" + bytes(500)),
                          ("text", b"time,T_em\n0,1\n"), ("pickled", pickle.dumps({"time": [0.0, 1.0]}))):
        directory = tmp_path / name
        directory.mkdir()
        (directory / "run.npz").write_bytes(content)
        files[name] = directory
    np.savez(tmp_path / "objects.npz", time=np.array([{"t": 0}], dtype=object))
    files["objects"] = tmp_path / "objects.npz"
    np.savez(tmp_path / "other.npz", x=np.arange(3.0))
    files["other"] = tmp_path / "other.npz"
    return files


@pytest.mark.parametrize("kind, words", [("truncated", "truncated or corrupted"), ("corrupted", "truncated or corrupted"),
                                         ("text", "not a .npz"), ("pickled", "pickled"), ("objects", "pickled"),
                                         ("other", "does not hold a gearsig run")])
def test_compare_refuses_damaged_run_files(kind, words, short_run, tmp_path, capsys):
    damaged = _damaged(tmp_path, short_run)[kind]
    code, out, err = _cli(["compare", str(short_run), str(damaged)], capsys)
    assert code == 2 and out == ""
    _one_clear_line(err, "B = ", words)


def test_compare_json_into_a_closed_pipe(short_run):
    # a real pipe whose reader has gone (`gearsig compare --json | head -c 0`): one line, status 2
    script = textwrap.dedent(f"""
        import os, sys
        read, write = os.pipe()
        os.close(read)
        os.dup2(write, 1)
        from coupling.cli import main
        sys.exit(main(["compare", {str(short_run)!r}, {str(short_run)!r}, "--json"]))
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2, done.stderr
    _one_clear_line(done.stderr, "broken pipe")


def test_paths_in_a_configuration_are_relative_to_its_directory(tmp_path, monkeypatch):
    from coupling.config import dump_config
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "wind.csv").write_text("t,v\n0,9\n100,9\n")
    params = get_preset("wind_4kw")
    text = dump_config(params).replace('kind = "constant"', 'kind = "file"\nfile = "wind.csv"', 1)
    assert 'file = "wind.csv"' in text
    (folder / "wind.toml").write_text(text)
    monkeypatch.chdir(tmp_path)  # elsewhere than the file: wind.csv is not in the current directory
    loaded = load_config("study/wind.toml")
    assert Path(loaded.drive.wind.file) == folder / "wind.csv"
    from coupling.wind import build_wind
    wind = build_wind(loaded.drive.wind, 1.0)
    assert wind.speed(0.5) == pytest.approx(9.0)


def test_compare_refuses_runs_of_different_drive_trains(short_run, tmp_path, capsys):
    from coupling.compare import check_same_drive_train
    from coupling.config import dump_config
    from coupling.results import RunResult
    paper, grc = get_preset("daneshi_far_2012"), load_config(ROOT / "examples" / "grc_750kw.toml")
    with pytest.raises(ParameterError) as error:
        check_same_drive_train(paper, grc)
    assert "different drive trains" in error.value.rule and "Z_sun = 34" in error.value.rule
    assert "Z_sun = 21" in error.value.rule and "4 kW against 2 pole pairs, 750 kW" in error.value.rule
    # the same gearbox with a fault, other damping or fidelity is what a comparison is for
    import dataclasses
    faulty = load_config(ROOT / "examples" / "sun_crack.toml")
    check_same_drive_train(paper, dataclasses.replace(faulty, fidelity="planar"))
    # on the command line: the paper's run against the same record labelled as a four-planet stage
    result = RunResult.load(short_run / "run.npz")
    result.metadata["parameters_toml"] = dump_config(load_config(ROOT / "examples" / "four_planets.toml"))
    other = tmp_path / "four_planets"
    other.mkdir()
    result.save(other / "run.npz")
    code, out, err = _cli(["compare", str(short_run), str(other)], capsys)
    assert code == 2 and out == ""
    _one_clear_line(err, "different drive trains", "3 planets against", "4 planets", "--allow-different")
    code, out, err = _cli(["compare", str(short_run), str(other), "--allow-different", "--json"], capsys)
    assert code == 0 and '"lines"' in out
