import os

import matplotlib

matplotlib.use("Agg")  # no window, ever
os.environ.setdefault("MPLBACKEND", "Agg")
# Test runs are short: compiling each new mesh law with numba (about 2 s, a fresh machine has no kernel cache)
# would cost more than it saves, so 'auto' takes the 'c' backend here: the generated kernels as Python, the
# step's user functions built by the C compiler (0.3 s a law; without one, Python serves); a step costs a
# fifth of the plain-Python kernels' (mbs_models.kernel_cache.resolve_backend). tests/test_kernels.py asks for
# numba and 'python' by name and checks that the forms give the same numbers.
os.environ.setdefault("GEARSIG_AUTO_KERNELS", "c")

import pytest  # noqa: E402

# The short run of a configuration file that several test modules check (each a few seconds of CPU,
# the planar example about ten): `gearsig run --config FILE` with these options, run once per session
# (no figures: their drawing, about 2 s a run, is checked by the runs that write them)
SHORT_RUN_OPTIONS = ("--settle", "0.02", "--record", "0.1", "--resolution", "10", "--no-figures")
# a run shared by tests in several modules is cached per pytest-xdist worker: the tests that share one carry
# this group mark, so that `--dist loadgroup` (pyproject.toml) sends them to the same worker and it runs once
SHARED_PLANAR_RUN = pytest.mark.xdist_group("planar_bearings_short_run")


@pytest.fixture(scope="session")
def short_config_run(tmp_path_factory):
    """short_config_run(path) -> (exit code, stdout, stderr, output directory) of
    ``gearsig run --config path`` + SHORT_RUN_OPTIONS + ``--json --quiet``, cached per file."""
    import contextlib
    import io

    from coupling.cli import main
    done = {}

    def run(path):
        key = str(path)
        if key not in done:
            out_dir = tmp_path_factory.mktemp("short_run")
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main(["run", "--config", key, *SHORT_RUN_OPTIONS, "--out", str(out_dir), "--json", "--quiet"])
            done[key] = (code, out.getvalue(), err.getvalue(), out_dir)
        return done[key]
    return run
