"""Build one C file into a Python extension module with the compiler the interpreter was built with.

Why not numba's toolchain (``numba.pycc.platform.Toolchain``), which :mod:`mbs_models.kernel_native` used
before: importing it imports numba (0.7 s on the 2-CPU test machine) and goes through distutils' compiler
classes, so a small generated module took 1.1 s to build there against 0.34 s for the one ``gcc`` call
below. That difference is what decides whether compiling a law pays on a short run (the ``'c'`` kernel
backend, :func:`mbs_models.kernel_cache.resolve_backend`), and the module then needs no numba at all.

The command is the interpreter's own: ``LDSHARED`` (the compiler and its flags for a shared object, e.g.
``gcc -pthread -shared``) and ``CCSHARED`` (``-fPIC``) from :mod:`sysconfig`, the interpreter's include
directory, ``-O2`` and the caller's flags; compiling and linking in one call. Where that cannot be had
(Windows, whose compiler :mod:`sysconfig` does not name) :class:`CompilerUnavailable` is raised and the
caller falls back.
"""
from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import sysconfig

# a compile that takes longer than this is stuck (a generated module builds in well under 2 s)
COMPILE_TIMEOUT_S = 120.0


class CompilerUnavailable(RuntimeError):
    """No C compiler to build an extension module with (the reason is the message)."""


def cxx_compiler() -> list[str]:
    """The C++ compiler and its flags: ``$CXX``, else the interpreter's build's, else c++, g++ or clang++ on the
    PATH; :class:`CompilerUnavailable` when there is none."""
    for candidate in (os.environ.get("CXX"), sysconfig.get_config_var("CXX"), "c++", "g++", "clang++"):
        if candidate:
            words = shlex.split(candidate)
            if shutil.which(words[0]):
                return words
    raise CompilerUnavailable("no C++ compiler (set CXX, or install g++)")


def extension_command(c_file: str, target: str, extra_flags: tuple[str, ...] = (), cxx: bool = False,
                      include_dirs: tuple[str, ...] = ()) -> list[str]:
    """The compiler call that builds ``c_file`` into the extension module ``target``:
    ``LDSHARED CCSHARED -O2 -I<include> -I<include_dirs> extra_flags c_file -o target``; with ``cxx`` the
    C++ compiler (:func:`cxx_compiler`) with ``-shared -fPIC`` in place of LDSHARED and CCSHARED (and, on
    macOS, Python's symbols left to the loader). Raises :class:`CompilerUnavailable` when the interpreter
    names no compiler for shared objects or that compiler is not on the PATH."""
    includes = ["-I" + d for d in (sysconfig.get_paths()["include"], *include_dirs)]
    if cxx:
        loader = ["-undefined", "dynamic_lookup"] if sys.platform == "darwin" else []
        return [*cxx_compiler(), "-shared", "-fPIC", "-O2", *includes, *extra_flags, c_file, *loader, "-o", target]
    if sys.platform == "win32":
        raise CompilerUnavailable("sysconfig names no C compiler on Windows")
    ldshared = sysconfig.get_config_var("LDSHARED")
    if not ldshared:
        raise CompilerUnavailable("the interpreter's build names no LDSHARED command")
    command = shlex.split(ldshared)
    if shutil.which(command[0]) is None:
        raise CompilerUnavailable(f"the C compiler {command[0]!r} (sysconfig LDSHARED) is not on the PATH")
    command += shlex.split(sysconfig.get_config_var("CCSHARED") or "")
    return [*command, "-O2", *includes, *extra_flags, c_file, "-o", target]


def build_extension(c_file: str, target: str, extra_flags: tuple[str, ...] = (), cxx: bool = False,
                    include_dirs: tuple[str, ...] = ()) -> None:
    """Compile and link ``c_file`` (C, or C++ with ``cxx``) into ``target`` (see :func:`extension_command`);
    raises :class:`CompilerUnavailable` without a compiler and RuntimeError with the compiler's last output
    lines when the build fails."""
    command = extension_command(c_file, target, extra_flags, cxx, include_dirs)
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=COMPILE_TIMEOUT_S,
                              cwd=os.path.dirname(os.path.abspath(c_file)))
    except (OSError, subprocess.TimeoutExpired) as error:
        raise CompilerUnavailable(f"{command[0]} could not be run ({error})") from None
    if done.returncode != 0 or not os.path.exists(target):
        tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-5:])
        raise RuntimeError(f"{command[0]} failed (exit {done.returncode}): {tail}")
