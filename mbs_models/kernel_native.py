"""Generated kernels as C: the flux form's, the parallel pairs' and the stages' Exudyn user functions as C
builtins, and the post-processing's per-sample series (the run's own lines over every solver
sample: :mod:`mbs_models.kernel_history`, :func:`electrical.machine_kernel.compiled_machine_series`)
(docs/model.md sections 12.2 and 12.4).

Why: in the flux form a step makes three calls into Python (two forces, one Jacobian). With the kernels
compiled by numba (ahead of time or JIT) each call still runs a Python function that unpacks Exudyn's two
lists into about 30 float arguments, and numba's wrapper then parses them one by one and boxes the returned
tuple: about 1 µs a call for about 0.15 µs of arithmetic (``benchmarks/run.py`` reports the split). Here the
same kernel text becomes one C function per kernel, and a small C wrapper reads Exudyn's lists, the runtime
floats and the arrays (the rotor voltages, the trapezoidal flux state, the Jacobian) bound once, and returns
the tuple, so a call enters no Python bytecode at all. Exudyn's binding still makes the lists and reads the
tuple back (about 1.5 µs a call); the module's plain-array entry points (the capsule ``cpp_entry``) let
:mod:`mbs_models.kernel_cpp` hand the same bodies to Exudyn as C++ functions it calls without any of that
(``direct=True``, as :mod:`mbs_models.kernel_functions` asks). A stage's kernels without T_em take the same wrapper, the
torsional Jacobian's own arguments through a small adapter (:func:`stage_user_functions`).

The modules' C text (the translated kernels and the wrappers around them) is written by
:mod:`mbs_models.kernel_c_modules`; this module builds, loads and binds them. The translation
(:mod:`mbs_models.kernel_c_translation`) is of the generated text itself (:mod:`mbs_models.codegen`: straight-line float arithmetic,
``if``/``elif``/``else``, ``cos``/``sin``/``floor``/``int``, float arrays indexed by constants or truncated
floats, module-level tables), parsed with :mod:`ast`: one law, one generator, and this is only its other
compiler. Every binary operation keeps the text's order and grouping and the C compiler contracts nothing
(``-ffp-contract=off``), so the results equal numba's to the last bit (``tests/test_kernel_native.py``). A text
with anything outside that subset raises :class:`Unsupported`, and the caller keeps numba's functions.

The compiled module lives in the kernel cache (:func:`mbs_models.kernel_cache.cache_directory`, with a
SHA-256 sidecar checked before loading, as the ahead-of-time kernels of :mod:`mbs_models.kernel_aot`):
``native/<python tag>-<machine>/gearsig_native_<hash>/gearsig_native.<ext>``, the hash of everything its C
text is made from. It is built by the interpreter's own C compiler (:mod:`mbs_models.c_compiler`; numba is
not needed, so the ``'c'`` kernel backend has it too); a failure is recorded in ``unavailable-native`` beside
it (then the Python functions serve), and ``GEARSIG_KERNEL_NATIVE=0`` turns the path off.
"""
from __future__ import annotations

import os
import shutil
import sys
import tempfile
import warnings
from typing import Callable

from . import kernel_aot
from .kernel_c_modules import (EXTENSION_NAME, ROWS_WRAPPER, STAGE_JACOBIAN_ADAPTER, USER_FUNCTIONS_WRAPPER,
                               flux_form_c_source, history_c_source)
from .kernel_c_translation import Unsupported, translate  # noqa: F401  (the callers' error and translator)

NATIVE_ENVIRONMENT = "GEARSIG_KERNEL_NATIVE"


def enabled() -> bool:
    """False when ``GEARSIG_KERNEL_NATIVE`` (or ``GEARSIG_KERNEL_AOT``) is '0', 'off', 'no' or 'false'."""
    off = ("0", "off", "no", "false")
    return os.environ.get(NATIVE_ENVIRONMENT, "1").strip().lower() not in off and kernel_aot.enabled()


def history_rows(source: str, sizes: tuple[int, int], runtime: int, group: int) -> Callable | None:
    """``rows(t, q, v, runtime, out)`` of the history kernel text ``source`` (:func:`history_c_source`),
    compiled once into the kernel cache; None when this path is off or unavailable."""
    from . import kernel_cache
    name = _module_name(source, ROWS_WRAPPER, (sizes, runtime, group))
    module = load_module(kernel_cache.cache_directory(), name,
                         lambda: history_c_source(source, sizes, runtime, group))
    return None if module is None else module.rows


def run_rows(rows: Callable, t, q, v, runtime: tuple, out, threads: int | None = None) -> None:
    """``rows`` (of :func:`history_rows`) over all samples, shared among ``threads`` threads (default: the
    CPUs this process may use, at most 4; one for fewer than 20 000 samples): each evaluates a contiguous part
    with the GIL released, into its own rows of ``out`` (the result is the same whatever the split)."""
    n = len(t)
    if threads is None:
        try:
            threads = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            threads = os.cpu_count() or 1
        threads = min(threads, 4)
    threads = max(1, min(int(threads), n // 10000))
    if threads == 1:
        rows(t, q, v, runtime, out)
        return
    import threading
    bounds = [n * k // threads for k in range(threads + 1)]
    errors: list[BaseException] = []

    def part(k):
        try:
            rows(t, q, v, runtime, out, bounds[k], bounds[k + 1])
        except BaseException as error:  # noqa: BLE001 (raised again in the caller's thread)
            errors.append(error)
    workers = [threading.Thread(target=part, args=(k,)) for k in range(1, threads)]
    for worker in workers:
        worker.start()
    part(0)
    for worker in workers:
        worker.join()
    if errors:
        raise errors[0]


# ---------------------------------------------------------------------------------------------------------
# Compiling and loading
# ---------------------------------------------------------------------------------------------------------

def module_path(cache: str, name: str) -> str:
    """Where the native module of kernel module ``name`` lives (whether or not it exists yet):
    ``<cache>/native/<python tag>-<machine>/<name>/``; its machine code depends on both, not on numba."""
    import importlib.machinery
    import platform
    tag = f"{sys.implementation.cache_tag}-{platform.machine() or 'unknown'}"
    return os.path.join(cache, "native", tag, name, EXTENSION_NAME + importlib.machinery.EXTENSION_SUFFIXES[0])


# no contraction into fused multiply-adds: the same roundings as numba's code
_C_FLAGS = ("-ffp-contract=off", "-fno-fast-math", "-w")


def build_module(path: str, prefix: str, make: Callable[[str], str], check: Callable[[str], None] | None = None
                 ) -> None:
    """Build an extension module into ``path`` whole or not at all: ``make(directory)`` builds it in a new
    private directory beside ``path`` and returns the file; ``check(file)`` may refuse it (by raising) before
    it is moved into place with its SHA-256 beside it (what :func:`import_verified` checks)."""
    directory = os.path.dirname(path)
    os.makedirs(directory, mode=0o700, exist_ok=True)
    build = tempfile.mkdtemp(dir=directory, prefix=prefix)
    try:
        staged = make(build)
        if check is not None:
            check(staged)
        digest = kernel_aot._file_hash(staged)
        os.replace(staged, path)
        kernel_aot._write_atomically(path + ".sha256", digest.encode())
    finally:
        shutil.rmtree(build, ignore_errors=True)


def _compile(path: str, c_source: str) -> None:
    """Build ``c_source`` into the module at ``path`` (and its SHA-256 sidecar), by the interpreter's own C
    compiler in one call (:mod:`mbs_models.c_compiler`: 0.3 s for a kernel), or where that names none
    (Windows) by numba's toolchain."""
    from . import c_compiler

    def make(build: str) -> str:
        c_file = os.path.join(build, EXTENSION_NAME + ".c")
        with open(c_file, "w") as f:
            f.write(c_source)
        staged = os.path.join(build, os.path.basename(path))
        try:
            c_compiler.build_extension(c_file, staged, _C_FLAGS)
        except c_compiler.CompilerUnavailable:
            _compile_with_numba(c_file, build, staged)
        return staged
    build_module(path, "native-build-", make)


def _compile_with_numba(c_file: str, build: str, staged: str) -> None:
    with warnings.catch_warnings():  # numba.pycc is "pending deprecation": expected (as in kernel_aot)
        warnings.simplefilter("ignore")
        from numba.pycc.platform import Toolchain
    tool = Toolchain()
    flags = [] if sys.platform == "win32" else list(_C_FLAGS)
    objects = tool.compile_objects([c_file], build, include_dirs=tool.get_python_include_dirs(), extra_cflags=flags)
    tool.link_shared(staged, objects, tool.get_python_libraries(), tool.get_python_library_dirs(),
                     export_symbols=["PyInit_" + EXTENSION_NAME])


# a change of the translation that the kernel text and the wrapper's text do not show asks for a new number
TRANSLATION_VERSION = 2


def _module_name(source: str, wrapper: str, shape) -> str:
    """The native module's name: the SHA-256 of everything its C text is made from (the kernel text, the
    wrapper, the sizes and the translator's version), so a cached module is never one of another text."""
    from . import kernel_cache
    key = f"{TRANSLATION_VERSION}\n{shape!r}\n{wrapper}\n{source}"
    return kernel_cache.module_name(key).replace("kernel", "native")


_LOADED: dict[str, object] = {}
_MARKER = "unavailable-native"


def import_verified(path: str, module_name: str):
    """The extension module at ``path`` (imported as ``module_name``) if the SHA-256 beside it matches its
    content and it imports, else None: the bytes hashed are the bytes executed."""
    import importlib.util
    try:
        with open(path + ".sha256") as f:
            expected = f.read().strip()
        if kernel_aot._file_hash(path) != expected:
            return None
        spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    except (OSError, ImportError):
        return None


def _import_module(path: str, name: str):
    """The native module at ``path`` of kernel module ``name`` (:func:`import_verified`)."""
    return import_verified(path, f"{name}.{EXTENSION_NAME}")


def recorded_reason(path: str, marker: str) -> str | None:
    """Why an earlier attempt found no module for ``path``, as it wrote in the file ``marker`` beside it, or None."""
    marker = os.path.join(os.path.dirname(path), marker)
    if os.path.exists(marker):
        with open(marker, errors="replace") as f:
            return f.read().strip() or "unknown"
    return None


def compile_or_record(path: str, marker: str, compile_: Callable[[], None]) -> bool:
    """``compile_()`` (which builds ``path``); True when it did, else the reason is written into the file
    ``marker`` beside ``path`` (so the failure costs one attempt, not one per run) and False."""
    try:
        compile_()
    except Exception as error:  # noqa: BLE001 (untranslatable, no compiler, a compile error, a failed check)
        try:
            os.makedirs(os.path.dirname(path), mode=0o700, exist_ok=True)
            kernel_aot._write_atomically(os.path.join(os.path.dirname(path), marker),
                                         f"{type(error).__name__}: {error}".encode())
        except OSError:
            pass  # nothing to remember it in: the next run tries again
        return False
    return True


def unavailable_reason(cache: str, name: str) -> str | None:
    """Why kernel module ``name`` has no native module (recorded by an earlier attempt), or None."""
    return recorded_reason(module_path(cache, name), _MARKER)


def load_module(cache: str, name: str, c_source: Callable[[], str]):
    """The native module of kernel module ``name`` (compiled from ``c_source()`` on first use), or None when
    the path is off, was found unavailable before (a file ``unavailable-native`` says why) or fails now."""
    if not enabled():
        return None
    path = module_path(cache, name)
    if path in _LOADED:
        return _LOADED[path]
    module = _import_module(path, name)
    if module is None and unavailable_reason(cache, name) is None \
            and compile_or_record(path, _MARKER, lambda: _compile(path, c_source())):  # else the Python ones
        module = _import_module(path, name)
    if module is not None:
        _LOADED[path] = module
    return module


def flux_form_user_functions(kernels, arrays: tuple, matrix, watch: Callable | None, period: int, container,
                             direct: bool = False) -> tuple[Callable, Callable] | None:
    """(forceUserFunction, jacobianUserFunction) of the flux form's connector as C builtins, from the text of
    ``kernels`` (a :class:`mbs_models.kernel_functions.FluxFormKernels`), bound to the 1-D float64 ``arrays``
    after the runtime floats (the rotor voltages [V], the trapezoidal flux state), the Jacobian array
    ``matrix`` (size × size, filled at every Jacobian call and handed over in ``container``, an
    ``exudyn.MatrixContainer``, or returned itself when ``container`` is None) and the watchdog
    ``watch(mbs, t)``, called every ``period`` Jacobian calls (it raises to stop the solver; None: none). The
    same arithmetic as :func:`mbs_models.kernel_functions.exudyn_flux_form_functions`' Python functions, to the
    bit. ``direct``: the same functions as C++ functions that Exudyn calls without entering Python
    (:mod:`mbs_models.kernel_cpp`) where that tier is available (called from Python they need the system).
    None when this path is off or unavailable (:func:`load_module`)."""
    return _user_functions(kernels.source, kernels.layout["size"], kernels.arguments, arrays, matrix, watch,
                           period, container, direct)


def stage_user_functions(kernels, matrix, container, direct: bool = False) -> tuple[Callable, Callable] | None:
    """The same for a stage's kernels without T_em (:class:`mbs_models.kernel_functions.StageKernels`,
    ``sun_torque`` False, with a Jacobian): :func:`mbs_models.kernel_functions.exudyn_force_function`'s and
    :func:`~mbs_models.kernel_functions.exudyn_jacobian_function`'s (torsional: the Jacobian's own arguments Ω_c,
    Ω_r) or :func:`~mbs_models.kernel_functions.exudyn_pair_functions`' Jacobian (planar) as C builtins."""
    from .kernel_c_translation import parameter_counts
    if kernels.sun_torque or kernels.jacobian is None:
        return None
    size, nf = kernels.size, len(kernels.force_arguments)
    if parameter_counts(kernels.source).get("jacobian") == 3 + 2 * size + nf + 1:  # the pairs' layout (planar)
        return _user_functions(kernels.source, size, kernels.force_arguments, (), matrix, None, 1, container, direct)
    extra = tuple(kernels.jacobian_arguments)
    return _user_functions(kernels.source, size, (*kernels.force_arguments, *extra), (), matrix, None, 1, container,
                           direct, stage_jacobian=len(extra))


def pair_user_functions(kernels, matrix, container, direct: bool = False) -> tuple[Callable, Callable] | None:
    """The same for a parallel pair's kernels (:class:`mbs_models.kernel_functions.PairKernels`, no arrays,
    no watchdog): :func:`mbs_models.kernel_functions.exudyn_pair_functions`' two functions as C builtins."""
    return _user_functions(kernels.source, kernels.size, kernels.arguments, (), matrix, None, 1, container, direct)


def _user_functions(source: str, size: int, arguments, arrays: tuple, matrix, watch, period: int, container,
                    direct: bool, stage_jacobian: int | None = None):
    from . import kernel_cache
    shape = (size, len(arguments), len(arrays)) + (() if stage_jacobian is None else (stage_jacobian,))
    wrapper = USER_FUNCTIONS_WRAPPER if stage_jacobian is None else STAGE_JACOBIAN_ADAPTER + USER_FUNCTIONS_WRAPPER
    name = _module_name(source, wrapper, shape)
    module = load_module(kernel_cache.cache_directory(), name,
                         lambda: flux_form_c_source(source, size, len(arguments), len(arrays), stage_jacobian))
    if module is None:
        return None
    fill = container.SetWithDenseMatrix if container is not None else None
    functions = module.user_functions(tuple(float(a) for a in arguments), tuple(arrays), matrix,
                                      watch if watch is not None else None, int(period), fill, container)
    if not direct:
        return functions
    from . import kernel_cpp  # the tier above: the same functions called by Exudyn without entering Python
    bound = kernel_cpp.bind(functions, module.cpp_entry)
    return functions if bound is None else bound


def user_function_tier(function) -> str:
    """How a connector's user function runs: 'c++' (called by Exudyn without entering Python,
    :mod:`mbs_models.kernel_cpp`), 'c' (a C builtin of this module), 'python' (a Python function: the
    readable law, or the glue around numba's kernels) or 'none'."""
    from . import kernel_cpp
    if function is None or function == 0:
        return "none"
    if kernel_cpp.is_direct(function):
        return "c++"
    if getattr(function, "__name__", None) in ("force_function", "jacobian_function") \
            and type(function).__name__ == "builtin_function_or_method":
        return "c"
    return "python"


def user_function_tiers(mbs) -> dict:
    """The tiers of the user functions of every ObjectGenericODE2 of ``mbs`` (the stages' and pairs'
    connectors): {'user_functions': the slowest tier among them ('c++', 'c', 'python'),
    'user_functions_by_connector': {object name: its force function's tier}, and, when compiled kernels run
    below the C++ tier, 'user_functions_note': why (:func:`mbs_models.kernel_cpp.unavailable_reason`)}."""
    order = ("c++", "c", "python")
    by_connector = {}
    for k in range(mbs.systemData.NumberOfObjects()):
        item = mbs.GetObject(k)
        if item.get("objectType") != "GenericODE2":
            continue
        tiers = []
        for parameter in ("forceUserFunction", "jacobianUserFunction"):
            value = mbs.GetObjectParameter(k, parameter)
            tier = user_function_tier(value.get("function") if isinstance(value, dict) else value)
            if tier != "none":
                tiers.append(tier)
        if tiers:
            by_connector[item.get("name") or str(k)] = max(tiers, key=order.index)
    if not by_connector:
        return {}
    slowest = max(by_connector.values(), key=order.index)
    out = {"user_functions": slowest, "user_functions_by_connector": by_connector}
    if "c" in by_connector.values():
        from . import kernel_cpp
        out["user_functions_note"] = kernel_cpp.unavailable_reason() or "every C++ slot was taken"
    return out
