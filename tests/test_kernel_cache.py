"""The kernel cache is code the next run executes: a private directory and a verified content hash."""
from __future__ import annotations

import os
import stat

import pytest

from mbs_models import kernel_cache
from mbs_models.validation import ParameterError

SOURCE = "def f(x):\n    return 2.0 * x\n"
ARITY = {"f": 1}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    path = tmp_path / "cache"
    monkeypatch.setenv(kernel_cache.CACHE_ENVIRONMENT, str(path))
    kernel_cache._MODULES.clear()
    yield path
    kernel_cache._MODULES.clear()


def _cached_path(cache) -> str:
    name = kernel_cache.module_name(SOURCE + kernel_cache._numba_trailer(ARITY))
    return os.path.join(str(cache), name + ".py")


def test_directory_is_created_private(cache):
    assert kernel_cache.cache_directory() == str(cache)
    assert stat.S_IMODE(os.lstat(cache).st_mode) == 0o700


def test_a_tampered_cached_module_is_refused_before_it_runs(cache, tmp_path):
    directory = kernel_cache.cache_directory()
    marker = tmp_path / "ran"
    path = _cached_path(cache)
    # the file carries the right name (the hash of the text gearsig would write) but other content
    with open(path, "w") as f:
        f.write(SOURCE + f"open({str(marker)!r}, 'w').close()\n")
    assert os.path.dirname(path) == directory
    with pytest.raises(ParameterError, match="does not match the hash in its name"):
        kernel_cache.load_source(SOURCE, ARITY, "numba")
    assert not marker.exists()


def test_an_intact_cached_module_passes_the_check(cache):
    kernel_cache.cache_directory()
    text = SOURCE + kernel_cache._numba_trailer(ARITY)
    path = _cached_path(cache)
    with open(path, "w") as f:
        f.write(text)
    assert kernel_cache._read_verified(path, kernel_cache.module_name(text)) == text


def test_a_directory_others_can_write_is_refused(cache):
    os.mkdir(cache, 0o700)
    os.chmod(cache, 0o777)
    with pytest.raises(ParameterError, match="writable by group or others"):
        kernel_cache.cache_directory()


def test_a_readable_directory_of_ones_own_is_closed(cache):
    os.mkdir(cache, 0o700)
    os.chmod(cache, 0o755)
    kernel_cache.cache_directory()
    assert stat.S_IMODE(os.lstat(cache).st_mode) == 0o700


def test_a_symbolic_link_is_refused(cache, tmp_path):
    target = tmp_path / "elsewhere"
    os.mkdir(target, 0o700)
    os.symlink(target, cache)
    with pytest.raises(ParameterError, match="symbolic link"):
        kernel_cache.cache_directory()


@pytest.mark.skipif(not hasattr(os, "getuid") or os.getuid() != 0, reason="needs root to give a directory away")
def test_another_users_directory_is_refused(cache):
    os.mkdir(cache, 0o700)
    os.chown(cache, 54321, 54321)
    with pytest.raises(ParameterError, match="belongs to another user"):
        kernel_cache.cache_directory()


def test_no_shared_fallback_when_the_directory_cannot_be_made(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv(kernel_cache.CACHE_ENVIRONMENT, str(blocker / "cache"))
    with pytest.raises(ParameterError, match="cannot be created") as error:
        kernel_cache.cache_directory()
    assert "GEARSIG_CACHE_DIR" in str(error.value) and "/tmp/gearsig" not in str(error.value)


# ---------------------------------------------------------------- kernels compiled ahead of time (kernel_aot)

AOT_SOURCE = ("from math import cos\n\n\ndef f(t, a, b):\n    return (a * cos(t) + b, a / b)\n\n\n"
              "def g(t, x, J):\n    J[0, 0] = t * x[0]\n    J[1, 1] = x[1] / t\n    return 0.0\n")
AOT_ARITY = {"f": 3, "g": (1, (1, 2))}


@pytest.fixture(scope="module")
def aot_cache(tmp_path_factory):
    """One cache for the module: its support objects compile once (about 3 s)."""
    pytest.importorskip("numba")
    return tmp_path_factory.mktemp("aot_cache")


def _load_in_process(cache_path, code: str, **env) -> str:
    import subprocess
    import sys
    environment = {k: v for k, v in os.environ.items() if k != "GEARSIG_KERNEL_AOT"}
    environment.update({kernel_cache.CACHE_ENVIRONMENT: str(cache_path), **env})
    prelude = (f"import sys, numpy as np; from mbs_models import kernel_cache as C; "
               f"F, path = C.load_source({AOT_SOURCE!r}, {AOT_ARITY!r}, 'numba'); ")
    out = subprocess.run([sys.executable, "-c", prelude + code], capture_output=True, text=True, env=environment)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip()


def test_an_ahead_of_time_module_computes_what_the_source_says_and_loads_without_numba(aot_cache):
    from mbs_models import kernel_aot
    if kernel_aot.toolchain_directory(str(aot_cache)) is None:
        pytest.skip("numba's metadata is missing")
    check = ("J = np.zeros((2, 2)); r = F['f'](0.3, 2.0, 0.0); F['g'](2.0, np.array([3.0, 5.0]), J); "
             "print(repr(r), repr(J.tolist()), type(F['f']).__name__, 'numba' in sys.modules)")
    first = _load_in_process(aot_cache, check)
    name = kernel_cache.module_name(AOT_SOURCE + kernel_cache._numba_trailer(AOT_ARITY))
    reason = kernel_aot.unavailable_reason(str(aot_cache), name)
    if reason is not None:
        pytest.skip(f"no ahead-of-time compilation here: {reason}")
    second = _load_in_process(aot_cache, check)
    import math
    # 2 cos 0.3 + 0 and 2/0 (the 'numpy' error model: inf, not ZeroDivisionError), J = diag(6, 2.5)
    expected = f"{(2.0 * math.cos(0.3), math.inf)!r} [[6.0, 0.0], [0.0, 2.5]]"
    assert first.startswith(expected) and second.startswith(expected)
    assert second.endswith("builtin_function_or_method False")  # the second process never imported numba


def test_a_changed_ahead_of_time_module_is_not_loaded(aot_cache):
    from mbs_models import kernel_aot
    name = kernel_cache.module_name(AOT_SOURCE + kernel_cache._numba_trailer(AOT_ARITY))
    _load_in_process(aot_cache, "pass")
    path = kernel_aot.module_path(str(aot_cache), name)
    if kernel_aot.unavailable_reason(str(aot_cache), name) is not None or not os.path.exists(path):
        pytest.skip("no ahead-of-time compilation here")
    with open(path, "ab") as f:
        f.write(b"\0")  # its content no longer matches its hash: built again, never imported as it is
    out = _load_in_process(aot_cache, "print(F['f'](0.0, 1.0, 1.0))")
    assert out == "(2.0, 1.0)"
    with open(path + ".sha256") as f:
        assert kernel_aot._file_hash(path) == f.read().strip()


def test_with_the_ahead_of_time_path_off_or_unavailable_numba_serves(tmp_path):
    pytest.importorskip("numba")
    from mbs_models import kernel_aot
    out = _load_in_process(tmp_path, "print(F['f'](0.0, 1.0, 1.0), 'numba' in sys.modules)", GEARSIG_KERNEL_AOT="0")
    assert out == "(2.0, 1.0) True"
    assert not os.path.exists(os.path.join(str(tmp_path), "aot"))
    # an earlier failed attempt is remembered: numba's JIT cache serves without trying again
    base = kernel_aot.toolchain_directory(str(tmp_path))
    os.makedirs(base)
    with open(os.path.join(base, kernel_aot.UNAVAILABLE), "w") as f:
        f.write("no C compiler")
    out = _load_in_process(tmp_path, "print(F['f'](0.0, 1.0, 1.0), 'numba' in sys.modules)")
    assert out == "(2.0, 1.0) True"
    name = kernel_cache.module_name(AOT_SOURCE + kernel_cache._numba_trailer(AOT_ARITY))
    assert kernel_aot.unavailable_reason(str(tmp_path), name) == "no C compiler"
    assert not os.path.exists(os.path.join(base, name))
