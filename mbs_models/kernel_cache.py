"""Loading generated kernels: the backend choice, numba compilation and the on-disk cache (docs/model.md
section 12).

A generated module (:mod:`mbs_models.codegen`) runs as plain Python (``backend='python'``, and ``'c'``,
whose C builtins :mod:`mbs_models.kernel_native` builds from the same text) or is compiled by numba
(``'numba'``). For numba it is written once to the user's cache directory as
``gearsig_kernel_<sha256 of its text>.py`` with a trailer that compiles its functions with
``numba.njit(signature, cache=True)``, so that numba's own on-disk cache (next to the file, in
``__pycache__``) serves the next process the machine code instead of compiling it again (about 2 s a law).
Before that, :func:`mbs_models.kernel_aot.load` tries the same functions compiled ahead of time into an
extension module, which loads without importing numba (0.6 s a process); numba's JIT cache serves where that
path is off or unavailable.

Safety of the cache (a cached module is code that the next run executes):

* the directory is the user's own: ``$GEARSIG_CACHE_DIR``, else ``$XDG_CACHE_HOME/gearsig/kernels``, else
  ``~/.cache/gearsig/kernels``; it is created with mode 0700, and it (and numba's ``__pycache__`` in it) must
  be a real directory owned by the user that no group or other user can write (one they can only read is
  closed to 0700): anything else is refused with a message that names the directory and the rule. There is no shared fallback (no fixed directory under /tmp
  that another user could have made first);
* a module's file name is the SHA-256 of its text, and on load the file's content is hashed again and must
  match, else it is refused as changed after it was written (the bytes that were hashed are the bytes that
  are executed: the file is read once).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import stat
import sys
import tempfile
import types
from typing import Any, Callable

from . import kernel_aot
from .validation import ParameterError

BACKENDS = ("numba", "c", "python")
KERNEL_CHOICES = ("auto", "numba", "c", "python", "none")
# 'python' or 'c': the backend 'auto' takes (short runs, test suites: no numba compilation)
AUTO_ENVIRONMENT = "GEARSIG_AUTO_KERNELS"
CACHE_ENVIRONMENT = "GEARSIG_CACHE_DIR"


def numba_available() -> bool:
    """True when numba can be imported (the ``fast`` extra)."""
    return importlib.util.find_spec("numba") is not None


def resolve_backend(choice: str) -> str | None:
    """'auto' → 'numba' when importable, else 'python'; 'none' → None (the readable user functions).

    The backends: 'numba' compiles every generated function (about 2 s a new law, then cached); 'python'
    runs the generated text as it is; 'c' runs it as Python too, except the parts that
    :mod:`mbs_models.kernel_native` translates to C for the connectors' user functions (the flux form's, the
    parallel pairs', a stage's), which the interpreter's own C compiler builds (about 0.5 s a module, cached;
    no numba; where no compiler is found, Python serves); its post-processing stays in numpy
    (:func:`compiles_series`).

    The environment variable GEARSIG_AUTO_KERNELS = 'python' or 'c' makes 'auto' take that backend even
    with numba installed: where runs are so short that compiling a new law with numba costs more than it
    saves (a test suite: ``tests/conftest.py`` sets 'c', and the kernel tests ask for numba by name)."""
    if choice not in KERNEL_CHOICES:
        raise ParameterError("kernels", choice, "must be one of " + ", ".join(map(repr, KERNEL_CHOICES)))
    if choice == "none":
        return None
    if choice == "auto":
        forced = os.environ.get(AUTO_ENVIRONMENT, "").strip().lower()
        if forced in ("python", "c"):
            return forced
        if forced and forced != "numba":
            raise ParameterError(AUTO_ENVIRONMENT, forced, "must be 'numba', 'c' or 'python' (the backend "
                                                           "'auto' takes), or unset")
        return "numba" if numba_available() else "python"
    if choice == "numba" and not numba_available():
        raise ParameterError("kernels", choice, "numba is not installed: pip install \".[fast]\" or use 'c' "
                                                "or 'python'")
    return choice


def has_c_builtins(backend: str | None) -> bool:
    """True when runs on ``backend`` take the generated text's C builtins for the connectors' user functions
    where :mod:`mbs_models.kernel_native` has them ('numba' and 'c'; 'python' stays plain Python throughout)."""
    return backend in ("numba", "c")


def compiles_series(backend: str | None) -> bool:
    """True when the post-processing's per-sample series (the mesh histories, T_em and the currents) are
    compiled too: on 'numba' only. 'c' is for short runs, where numpy computes them in milliseconds and
    compiling each would take about 0.5 s (two of a run's four C modules)."""
    return backend == "numba"


def _refuse(path: str, rule: str):
    return ParameterError(CACHE_ENVIRONMENT, path, f"the kernel cache directory {rule}; set {CACHE_ENVIRONMENT} "
                                                   "to a directory of your own (it is created with mode 0700) or "
                                                   "use --kernels python")


def check_private_directory(path: str) -> str:
    """Refuse (ParameterError) ``path`` unless it is a real directory (not a symbolic link) owned by this user
    that neither group nor others can write; one that they can only read or enter (e.g. 0755, as gearsig
    0.2 made it) is closed to mode 0700. Returns ``path``."""
    try:
        info = os.lstat(path)
    except OSError as error:
        raise _refuse(path, f"cannot be read ({error.strerror})") from None
    if stat.S_ISLNK(info.st_mode):
        raise _refuse(path, "is a symbolic link (it must be a directory of its own)")
    if not stat.S_ISDIR(info.st_mode):
        raise _refuse(path, "is not a directory")
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        raise _refuse(path, f"belongs to another user (uid {info.st_uid}, you are {os.getuid()})")
    if info.st_mode & 0o022:  # others could have written into it: nothing in it can be trusted
        raise _refuse(path, f"is writable by group or others (mode {stat.S_IMODE(info.st_mode):04o}; it must be "
                            "0700): its content cannot be trusted")
    if info.st_mode & 0o077:
        os.chmod(path, 0o700)
    return path


def cache_directory() -> str:
    """The user's kernel cache directory (see the module docstring), created with mode 0700 if missing and
    checked by :func:`check_private_directory` (numba's ``__pycache__`` inside it too, when present)."""
    base = os.environ.get(CACHE_ENVIRONMENT)
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        base = os.path.join(xdg, "gearsig", "kernels")
    base = os.path.abspath(base)
    if not os.path.lexists(base):
        try:
            os.makedirs(os.path.dirname(base), exist_ok=True)
        except OSError as error:
            raise _refuse(base, f"cannot be created ({error.strerror})") from None
        try:
            os.mkdir(base, 0o700)
        except FileExistsError:
            pass  # made by a parallel worker meanwhile: checked below like any other
        except OSError as error:
            raise _refuse(base, f"cannot be created ({error.strerror})") from None
    check_private_directory(base)
    if not os.access(base, os.W_OK | os.X_OK):
        raise _refuse(base, "is not writable")
    numba_cache = os.path.join(base, "__pycache__")
    if os.path.lexists(numba_cache):
        check_private_directory(numba_cache)
    return base


_ARRAY_TYPES = {1: "_numba.float64[::1], ", 2: "_numba.float64[:, ::1], "}


def _numba_trailer(arity: dict) -> str:
    lines = ["", "import numba as _numba", ""]
    for name, count in arity.items():
        floats, arrays = (count, ()) if isinstance(count, int) else count
        if isinstance(arrays, int):
            arrays = (1,) * arrays
        sig = "(" + "".join(["_numba.float64, "] * floats) + "".join(_ARRAY_TYPES[d] for d in arrays) + ")"
        lines.append(f"{name} = _numba.njit({sig}, cache=True, error_model='numpy')({name})")
    return "\n".join(lines) + "\n"


def _direct(dispatcher):
    """The compiled entry point of a numba function with one signature: it skips the dispatcher's argument
    typing (about 0.3 µs of a 20-float call). Falls back to the dispatcher if numba's layout differs."""
    try:
        return dispatcher.overloads[dispatcher.signatures[0]].entry_point
    except (AttributeError, IndexError, KeyError):
        return dispatcher


def module_name(text: str) -> str:
    """The cached module's name: ``gearsig_kernel_`` + the first 32 hex digits of the SHA-256 of ``text``."""
    return "gearsig_kernel_" + hashlib.sha256(text.encode()).hexdigest()[:32]


def _read_verified(path: str, name: str) -> str:
    """The cached module's text, refused unless its SHA-256 matches its name (written by :func:`load_source`)."""
    with open(path, "rb") as f:
        data = f.read()
    if "gearsig_kernel_" + hashlib.sha256(data).hexdigest()[:32] != name:
        raise ParameterError("kernel cache", path, "its content does not match the hash in its name: the file was "
                                                   "changed after gearsig wrote it; delete it (or the whole "
                                                   "directory) and run again")
    return data.decode()


def load_source(source: str, arity: dict, backend: str = "numba"
                ) -> tuple[dict[str, Callable], str | None]:
    """Load generated functions: {name: callable}, and the module file (numba) or None.

    ``arity`` gives each function's arguments: an int n (n float64), or (n, dims): n float64 then one
    C-contiguous float64 array per entry of dims (1 or 2 dimensions; an int k means k 1-D arrays). 'python' executes ``source`` as it is; 'numba' writes it once, with a trailer that
    compiles every function of ``arity`` by ``numba.njit(signature, cache=True)``, to :func:`cache_directory`
    and executes the verified file (numba's cache is keyed on that file, so a second process loads the
    machine code instead of compiling it)."""
    if backend not in BACKENDS:
        raise ParameterError("kernels", backend, "must be one of " + ", ".join(map(repr, BACKENDS)))
    key = (source, backend, tuple(sorted(arity.items())))
    if key in _MODULES:
        return _MODULES[key]
    text = source + _numba_trailer(arity)  # the module file, named after its whole text
    name = module_name(text)
    if backend in ("python", "c"):  # 'c': kernel_native builds its C builtins from the same text
        namespace: dict[str, Any] = {"__name__": name}
        exec(compile(source, f"<gearsig kernel {name[15:31]}>", "exec"), namespace)
        out = ({fn: namespace[fn] for fn in arity}, None)
    else:
        directory = cache_directory()
        path = os.path.join(directory, name + ".py")
        if not os.path.exists(path):
            # written once (numba's cache index is keyed on the file's time stamp), atomically
            fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
            with os.fdopen(fd, "w") as f:
                f.write(text)
            os.replace(tmp, path)
        verified = _read_verified(path, name)
        # the same functions compiled ahead of time load without importing numba (kernel_aot)
        compiled = kernel_aot.load(directory, name, source, arity)
        if compiled is not None:
            out = (compiled, path)
            _MODULES[key] = out
            return out
        module = types.ModuleType(name)
        module.__file__ = path
        sys.modules[name] = module
        # compiled from the verified text under the file's name: numba's cache locator finds the file by it
        exec(compile(verified, path, "exec"), module.__dict__)
        out = ({fn: _direct(getattr(module, fn)) for fn in arity}, path)
    _MODULES[key] = out
    return out


_MODULES: dict[tuple, tuple[dict[str, Callable], str | None]] = {}
