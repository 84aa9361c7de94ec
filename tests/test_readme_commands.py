"""Every command of the README runs: each `gearsig ...` line of its bash blocks is run in-process through
coupling.cli.main, outputs into a temporary directory, a Dask LocalCluster standing in for tcp://HOST:8786.

Two forms: short records (--record/--settle shortened for run, sweep and paper; a few by default, the rest
slow), and every simulating command exactly as the README gives it (slow: `python -m pytest -m slow`).
The Python example runs in both forms too. `pip install`, `pytest`, the virtual-environment steps and
`python examples/...` lines are not gearsig commands (the suite is running; tests/test_examples.py runs the
examples)."""
import re
import shlex
from pathlib import Path

import pytest

from coupling.cli import main

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")
SHORT = {"--record": "0.1", "--settle": "0.02", "--resolution": "10"}  # 10 Hz: what a 0.1 s record resolves
SIMULATING = ("run", "sweep", "paper")
SLOW_UNLESS_DEFAULT = SIMULATING + ("compare", "measure", "bandwidth-study")  # they run the commands whose
# outputs they read; the bandwidth study runs its fourteen cases in full


def _bash_commands() -> list[list[str]]:
    """The gearsig commands of the README's bash blocks, as argument lists (continuation lines joined,
    comments dropped, `a && b` split)."""
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", README, re.S):
        text = block.replace("\\\n", " ")
        for line in text.splitlines():
            for part in line.split("&&"):
                words = shlex.split(part, comments=True)
                if not words:
                    continue
                if words[0] == "gearsig":
                    commands.append(words[1:])
                elif words[0] == "python" and len(words) == 2 and words[1].startswith("examples/"):
                    assert (ROOT / words[1]).is_file(), words  # an example script (tests/test_examples.py)
                else:  # pip install, python -m pytest, the venv and its activation: not commands of gearsig
                    assert words[:3] in (["python", "-m", "pip"], ["python", "-m", "pytest"],
                                         ["python3", "-m", "venv"]) or words == [".", ".venv/bin/activate"], words
    return commands


COMMANDS = _bash_commands()
# the default suite runs these (a few seconds); every other README command is @slow (python -m pytest -m slow)
# (test_sweep.py runs sweeps of its own by default; the README's eight-case sweep is slow here)
DEFAULT = {"paper --out paper_results", "run --stiffness constant --json --quiet", "compare healthy sun_crack --json"}


def _param(argv):
    text = " ".join(argv)
    slow = argv and argv[0] in SLOW_UNLESS_DEFAULT and text not in DEFAULT
    return pytest.param(argv, id=text[:70], marks=[pytest.mark.slow] if slow else [])


def test_the_readmes_sweeps_write_distinct_directories():
    """A user runs the README's commands one after the other in one directory: two sweeps into the same --out
    (the default gearsig_sweep) would make the second refuse the first's results."""
    outs = []
    for argv in COMMANDS:
        if argv and argv[0] == "sweep" and "--resume" not in argv and "--dry-run" not in argv:
            outs.append(argv[argv.index("--out") + 1] if "--out" in argv else "gearsig_sweep")
    assert len(outs) > 3 and len(outs) == len(set(outs)), outs


def test_the_readme_has_its_commands():
    names = {c[0] for c in COMMANDS if c}
    assert {"describe", "steady", "machine-curve", "modes", "run", "paper", "sweep"} <= names
    assert ["--version"] in COMMANDS


def _shortened(argv: list[str], tmp_path: Path, scheduler: str | None) -> list[str]:
    out = []
    words = iter(argv)
    for word in words:
        if word in SHORT and argv[0] in SIMULATING:
            next(words)
            continue
        if word == "--out":
            target = next(words)
            out += [word, str(tmp_path / target.strip("/").replace("/", "_"))]
            continue
        if word == "--scheduler":
            next(words)
            out += [word, scheduler]
            continue
        if word == "--workers" and argv[0] == "sweep" and "--scheduler" in argv:
            next(words)
            continue
        if (ROOT / word).is_file():  # a file of the repository (examples/...)
            word = str(ROOT / word)
        out.append(word)
    if argv[0] in SIMULATING:
        for option, value in SHORT.items():
            if option != "--resolution" or argv[0] != "paper":  # paper derives its resolution from --record
                out += [option, value]
    return out


def _inputs_of(argv: list[str]) -> list[list[str]]:
    """The README commands whose --out directory ``argv`` (a compare or a measure) reads: its two runs, the
    sweep of ``--severity DIR``, the run directory it measures."""
    if argv and argv[0] == "measure":  # measures the run directory a command above wrote
        wanted = [argv[1]]
    elif not argv or argv[0] != "compare":
        return []
    else:
        wanted = [w for w in argv[1:] if not w.startswith("-")]
    if "--severity" in argv:
        wanted = [argv[argv.index("--severity") + 1]]
    made = {c[c.index("--out") + 1]: c for c in COMMANDS if "--out" in c and c[0] != "compare"}
    return [made[w] for w in wanted if w in made]


@pytest.fixture(scope="module")
def scheduler():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_the_default_subset_is_in_the_readme():
    assert DEFAULT <= {" ".join(c) for c in COMMANDS}


@pytest.mark.parametrize("argv", [_param(c) for c in COMMANDS])
def test_readme_command_runs(argv, tmp_path, monkeypatch, capsys, request):
    monkeypatch.chdir(tmp_path)  # whatever a command writes without --out (paper, sweep: their default folder) lands here
    address = request.getfixturevalue("scheduler") if "--scheduler" in argv else None
    if argv == ["--version"]:
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 0 and capsys.readouterr().out.startswith("gearsig ")
        return
    if "--resume" in argv:  # resumes the sweep of the line above it: run that first
        main(_shortened(["sweep", "--vary", "load=0:1:0.25", "--workers", "2", "--out", "sweep_load", "--quiet"],
                        tmp_path, None))
    for needed in _inputs_of(argv):  # compare reads the outputs of the README's commands above it
        assert main(_shortened(needed + ["--quiet"], tmp_path, None)) == 0
    status = main(_shortened(argv, tmp_path, address))
    captured = capsys.readouterr()
    assert status == 0, captured.err[-3000:]
    assert "Traceback" not in captured.err


# ------------------------------------------------------------------------------- the README's commands in full
FULL = [c for c in COMMANDS if c and c[0] in SLOW_UNLESS_DEFAULT]
MADE = {c[c.index("--out") + 1] for c in COMMANDS if "--out" in c and c[0] != "compare"}


@pytest.fixture(scope="module")
def full_outputs(tmp_path_factory):
    """One directory for the full-form outputs: a compare reads the runs the README made above it."""
    return tmp_path_factory.mktemp("readme_full")


def _in_full(argv: list[str], out_dir: Path, scheduler: str | None) -> list[str]:
    """The README's command as written, with its --out under ``out_dir``, files of the repository by their
    path and the scheduler replaced by a LocalCluster's address (its --workers dropped, as the README
    gives none with it)."""
    out, words = [], iter(argv)
    for word in words:
        if word == "--out":
            out += [word, str(out_dir / next(words).strip("/").replace("/", "_"))]
        elif word == "--scheduler":
            next(words)
            out += [word, scheduler]
        elif (ROOT / word).is_file():
            out.append(str(ROOT / word))
        elif argv[0] == "compare" and word in MADE:
            out.append(str(out_dir / word))  # a directory an earlier README command wrote
        else:
            out.append(word)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("argv", FULL, ids=[" ".join(c)[:70] for c in FULL])
def test_readme_command_runs_in_full(argv, full_outputs, monkeypatch, capsys, request):
    """The README's command exactly as given (full settle and record): it must succeed, as a user runs it."""
    monkeypatch.chdir(full_outputs)
    monkeypatch.delenv("GEARSIG_AUTO_KERNELS", raising=False)  # 'auto' kernels as a user gets them (numba)
    address = request.getfixturevalue("scheduler") if "--scheduler" in argv else None
    if "--resume" in argv and not (full_outputs / "sweep_load" / "summary.csv").exists():
        assert main(_in_full(["sweep", "--vary", "load=0:1:0.25", "--workers", "2", "--out", "sweep_load",
                              "--quiet"], full_outputs, None)) == 0
    for needed in _inputs_of(argv):  # the runs a compare reads, unless the README's commands above made them
        target = needed[needed.index("--out") + 1]
        if not (full_outputs / target).exists():
            assert main(_in_full(needed + ["--quiet"], full_outputs, None)) == 0
    status = main(_in_full(argv, full_outputs, address))
    captured = capsys.readouterr()
    assert status == 0, captured.err[-3000:]
    assert "Traceback" not in captured.err


@pytest.mark.slow
def test_readme_python_example_runs_in_full(tmp_path, monkeypatch):
    code = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("GEARSIG_AUTO_KERNELS", raising=False)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert (tmp_path / "half_load.npz").exists() and namespace["study"].ok


def test_readme_python_example_runs(tmp_path, monkeypatch):
    code = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    code = code.replace("coupling.RunProtocol(load=0.5)",
                        "coupling.RunProtocol(load=0.5, settle_time=0.02, record_time=0.1, resolution=10)")
    code = code.replace('out="sweep_load"', 'out="sweep_load", protocol=coupling.RunProtocol(settle_time=0.02, '
                                             'record_time=0.1, resolution=10), outputs="lines"')
    assert "settle_time=0.02" in code
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert (tmp_path / "half_load.npz").exists() and (tmp_path / "half_load.mat").exists()
    assert namespace["study"].ok
