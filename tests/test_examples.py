"""Every script in examples/ runs to the end from a clean process (they are what users copy first)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import SHARED_PLANAR_RUN

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.py"))


def test_there_are_examples():
    assert len(EXAMPLES) >= 4


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert "WARNING" not in proc.stdout + proc.stderr  # nothing the example does not explain


# ---- every configuration file: describe, modes and a short run -----------------------
CONFIGS = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.toml"))


def _cli(argv):
    import contextlib
    import io

    from coupling.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_there_are_configuration_files():
    assert len(CONFIGS) >= 5


@pytest.mark.parametrize("config", [pytest.param(p, marks=SHARED_PLANAR_RUN) if p.name == "planar_bearings.toml"
                                    else p for p in CONFIGS], ids=lambda p: p.name)
def test_configuration_file_describes_modes_and_runs(config, short_config_run):
    import json
    import math
    code, out, err = _cli(["describe", "--config", str(config), "--json"])
    assert code == 0, err
    assert json.loads(out)["name"]
    code, out, err = _cli(["modes", "--config", str(config), "--json"])
    assert code == 0, err
    modes = json.loads(out)
    assert modes["natural_frequencies_hz"][0] == 0.0 and max(modes["natural_frequencies_hz"]) > 1e3
    # short: 0.12 s of simulated time (3000 steps at the default 4e-5 s; conftest.SHORT_RUN_OPTIONS),
    # whatever the file's fidelity
    code, out, err, _ = short_config_run(config)
    assert code == 0, err
    summary = json.loads(out)
    from coupling.config import load_config
    rated = load_config(config).generator.rated_torque  # each file's own machine (GRC: 4.06 kN·m)
    assert summary["mean_torque_Nm"] == pytest.approx(-rated, rel=0.02)
    assert all(math.isfinite(line["level_db"]) for line in summary["lines"])


def test_rectangular_waveform_is_refused_before_the_run(tmp_path):
    """The exact rectangle's jumps stop Newton at a random time (examples/standard_30_15_60.toml did at
    0.876 s): the run refuses it at once, names the waveform and what to use instead, writes nothing."""
    import dataclasses

    from coupling.config import load_config
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    from mbs_models.validation import ParameterError
    params = load_config(CONFIGS[0].parent / "standard_30_15_60.toml")
    rectangular = dataclasses.replace(params, gearbox=dataclasses.replace(
        params.gearbox, mesh=dataclasses.replace(params.gearbox.mesh, waveform="rectangular")))
    with pytest.raises(ParameterError) as error:
        run_drivetrain(rectangular, RunProtocol(settle_time=0.02, record_time=0.1, resolution=10.0))
    assert error.value.path == "gearbox.mesh.waveform" and error.value.value == "rectangular"
    assert "'smoothed'" in error.value.rule and "'fourier'" in error.value.rule
    # constant stiffness has no jump: the same file runs with --stiffness constant
    run_drivetrain(rectangular, RunProtocol(settle_time=0.02, record_time=0.1, resolution=10.0, stiffness="constant"))


def test_divergence_at_a_stiffness_jump_names_cause_and_remedy(monkeypatch):
    """Without the refusal, the rectangle stops Newton where a mesh stiffness jumps: the message says so,
    names the remedy, and blames no member whose speed barely moved (the old message blamed the carrier)."""
    import dataclasses

    import coupling.run
    from coupling.config import load_config
    from coupling.protocol import RunProtocol
    from coupling.run import RunDiverged, run_drivetrain
    params = load_config(CONFIGS[0].parent / "standard_30_15_60.toml")
    rectangular = dataclasses.replace(params, gearbox=dataclasses.replace(
        params.gearbox, mesh=dataclasses.replace(params.gearbox.mesh, waveform="rectangular")))
    monkeypatch.setattr(coupling.run, "refuse_jumping_waveform", lambda params, protocol: None)
    with pytest.raises(RunDiverged) as error:
        run_drivetrain(rectangular, RunProtocol(settle_time=0.9, record_time=0.1, resolution=10.0))
    message = str(error.value)
    assert 0.0 < error.value.time < 0.9
    assert "Newton did not converge" in error.value.cause and "jumps" in error.value.cause
    assert "'rectangular'" in error.value.cause and "'smoothed'" in error.value.remedy
    assert error.value.member.startswith("the drive train") and "carrier" not in error.value.member
    assert "Likely cause:" in message and "Remedy:" in message
