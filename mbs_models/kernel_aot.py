"""Generated kernels compiled ahead of time into small extension modules, so that a run loads machine code
without importing numba (docs/model.md section 12).

Loading numba's own cache costs a process about 0.6 s before the first step: numba's import, the
initialisation of its type registries (which imports scipy.linalg to look for BLAS) and the unpickling of each
cached function. The same functions compiled by numba's ahead-of-time compiler (``numba.pycc``) into an
extension module load in well under a millisecond and call as fast (to within 0.1 µs a call).

A kernel module is compiled once, when it is first needed, at about the cost of numba's first JIT compile: the
LLVM part is the same, and the C support code that every such module links (numba's helper library, about 3 s
of gcc) is compiled once per machine and kept. Everything lives in the kernel cache directory
(:func:`mbs_models.kernel_cache.cache_directory`, private to the user)::

    aot/<numba version>-<python tag>-<machine>/support/*.o              the support objects, once
    aot/<numba version>-<python tag>-<machine>/<module name>/gearsig_aot.<ext>   one module per kernel text
    ... /<module name>/gearsig_aot.<ext>.sha256                          its hash, checked before it is loaded

Every module carries the same extension name, ``gearsig_aot`` (so the support objects can be shared), in a
directory of its own named after the SHA-256 of the kernel's text. Compiling needs a C compiler and
``numba.pycc``; where either is missing, or a kernel does not compile, a file ``unavailable`` records why and
the kernel is loaded from numba's JIT cache as before (so the failure costs one attempt, not one per run).
``GEARSIG_KERNEL_AOT=0`` turns the ahead-of-time path off.
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import shutil
import sys
import tempfile
import warnings
from typing import Callable

AOT_ENVIRONMENT = "GEARSIG_KERNEL_AOT"
EXTENSION_NAME = "gearsig_aot"  # every module's name inside its file (the shared support objects need one)
UNAVAILABLE = "unavailable"


def enabled() -> bool:
    """False when ``GEARSIG_KERNEL_AOT`` is '0', 'off', 'no' or 'false'."""
    return os.environ.get(AOT_ENVIRONMENT, "1").strip().lower() not in ("0", "off", "no", "false")


def _numba_version() -> str | None:
    """numba's version without importing numba (its import is what this module avoids), or None."""
    try:
        from importlib.metadata import version
        return version("numba")
    except Exception:  # noqa: BLE001 (not installed or no metadata: no ahead-of-time modules)
        return None


def toolchain_directory(cache: str) -> str | None:
    """``<cache>/aot/<numba version>-<python tag>-<machine>``: machine code depends on all three."""
    numba_version = _numba_version()
    if numba_version is None:
        return None
    tag = f"numba{numba_version}-{sys.implementation.cache_tag}-{platform.machine() or 'unknown'}"
    return os.path.join(cache, "aot", tag)


def _file_hash(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def module_path(cache: str, name: str) -> str | None:
    """Where the compiled module of kernel module ``name`` lives (whether or not it exists yet)."""
    base = toolchain_directory(cache)
    if base is None:
        return None
    return os.path.join(base, name, EXTENSION_NAME + importlib.machinery.EXTENSION_SUFFIXES[0])


def _import(path: str, name: str, functions) -> dict[str, Callable] | None:
    """The compiled functions of the module at ``path``, or None when it is missing, its hash file does not
    match its content (a half-written or replaced file), or it does not import."""
    try:
        with open(path + ".sha256") as f:
            expected = f.read().strip()
        if _file_hash(path) != expected:
            return None
        spec = importlib.util.spec_from_file_location(f"{name}.{EXTENSION_NAME}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return {fn: getattr(module, fn) for fn in functions}
    except (OSError, ImportError, AttributeError):
        return None


def _write_atomically(path: str, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _record_unavailable(directory: str, reason: str) -> None:
    try:
        os.makedirs(directory, mode=0o700, exist_ok=True)
        _write_atomically(os.path.join(directory, UNAVAILABLE), reason.encode())
    except OSError:
        pass  # nothing to remember it in: the next run tries again


def unavailable_reason(cache: str, name: str) -> str | None:
    """Why kernel module ``name`` has no compiled module (recorded by an earlier attempt), or None."""
    base = toolchain_directory(cache)
    if base is None:
        return "numba is not installed"
    for directory in (base, os.path.join(base, name)):
        marker = os.path.join(directory, UNAVAILABLE)
        if os.path.exists(marker):
            with open(marker, errors="replace") as f:
                return f.read().strip() or "unknown"
    return None


def _pycc():
    """numba.pycc's compiler class (its import warns that the module is pending deprecation: expected here)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from numba.pycc import CC
    return CC


def _argument_types(count):
    """numba types of one function's arguments from its arity entry (see
    :func:`mbs_models.kernel_cache.load_source`): n float64, then C-contiguous float64 arrays."""
    import numba
    floats, arrays = (count, ()) if isinstance(count, int) else count
    if isinstance(arrays, int):
        arrays = (1,) * arrays
    array_types = {1: numba.float64[::1], 2: numba.float64[:, ::1]}
    return (numba.float64,) * floats + tuple(array_types[d] for d in arrays)


class _NumpyErrorModel:
    """numba.pycc compiles with numba's default 'python' error model; the JIT kernels use 'numpy' (a float
    division by zero gives inf or nan, which the run's watchdog reports, instead of raising inside Exudyn's
    call). Swaps the compiler's flags class for one with the 'numpy' model while a module compiles."""

    def __enter__(self):
        import numba.pycc.compiler as compiler
        base = compiler.Flags
        self._module, self._saved = compiler, base

        class Flags(base):
            def __init__(self, *args, **kwargs):
                super().__init__(*args, **kwargs)
                self.error_model = "numpy"
        compiler.Flags = Flags
        return self

    def __exit__(self, *exc):
        self._module.Flags = self._saved
        return False


def _support_objects(base: str, compiler) -> list[str]:
    """The support objects every module links (numba's helper library and runtime, compiled with the shared
    extension name), compiled once into ``<base>/support``."""
    support = os.path.join(base, "support")
    if os.path.isdir(support):
        objects = sorted(os.path.join(support, f) for f in os.listdir(support) if f.endswith(".o"))
        if objects:
            return objects
    os.makedirs(base, mode=0o700, exist_ok=True)
    build = tempfile.mkdtemp(dir=base, prefix="support-build-")
    try:
        built = compiler._compile_mixins(build)
        staged = tempfile.mkdtemp(dir=base, prefix="support-")
        for k, obj in enumerate(built):  # flattened; distutils nests them under the sources' paths
            shutil.copy(obj, os.path.join(staged, f"{k:02d}_{os.path.basename(obj)}"))
        try:
            os.rename(staged, support)
        except OSError:  # made by a parallel process meanwhile: use theirs
            shutil.rmtree(staged, ignore_errors=True)
    finally:
        shutil.rmtree(build, ignore_errors=True)
    return sorted(os.path.join(support, f) for f in os.listdir(support) if f.endswith(".o"))


def _compile(path: str, source: str, arity: dict) -> None:
    """Compile the functions of ``arity`` in ``source`` into the extension module ``path`` (and its hash)."""
    CC = _pycc()
    namespace: dict = {"__name__": EXTENSION_NAME}
    exec(compile(source, f"<gearsig kernel for {os.path.basename(os.path.dirname(path))}>", "exec"), namespace)
    compiler = CC(EXTENSION_NAME, source_module=sys.modules[__name__])
    for fn, count in arity.items():
        compiler.export(fn, _argument_types(count))(namespace[fn])  # the return type is inferred
    base = os.path.dirname(os.path.dirname(path))
    support = _support_objects(base, compiler)
    directory = os.path.dirname(path)
    os.makedirs(directory, mode=0o700, exist_ok=True)
    build = tempfile.mkdtemp(dir=directory, prefix="build-")
    try:
        with _NumpyErrorModel():
            objects, exports = compiler._compile_object_files(build)
        tool = compiler._toolchain
        staged = os.path.join(build, os.path.basename(path))
        tool.link_shared(staged, objects + support, tool.get_python_libraries(), tool.get_python_library_dirs(),
                         export_symbols=exports, extra_ldflags=compiler._get_extra_ldflags())
        digest = _file_hash(staged)
        os.replace(staged, path)
        _write_atomically(path + ".sha256", digest.encode())
    finally:
        shutil.rmtree(build, ignore_errors=True)


def load(cache: str, name: str, source: str, arity: dict) -> dict[str, Callable] | None:
    """The functions of ``arity`` compiled ahead of time from ``source`` (the kernel module ``name``'s text
    without numba's trailer): imported when compiled before, else compiled now and imported. None when the
    path is off (:func:`enabled`), was found unavailable before, or fails now (the reason is recorded): the
    caller then loads numba's JIT cache."""
    if not enabled():
        return None
    path = module_path(cache, name)
    if path is None:
        return None
    functions = _import(path, name, arity)
    if functions is not None:
        return functions
    if unavailable_reason(cache, name) is not None:
        return None
    base = os.path.dirname(os.path.dirname(path))
    try:
        _pycc()
    except Exception as error:  # noqa: BLE001 (numba without pycc: the JIT path serves)
        _record_unavailable(base, f"numba.pycc cannot be imported: {error}")
        return None
    try:
        _compile(path, source, arity)
    except Exception as error:  # noqa: BLE001 (a compiler error of any kind: record it, use the JIT path)
        support_missing = not os.path.isdir(os.path.join(base, "support"))
        _record_unavailable(base if support_missing else os.path.dirname(path),
                            f"{type(error).__name__}: {error}")
        return None
    return _import(path, name, arity)
