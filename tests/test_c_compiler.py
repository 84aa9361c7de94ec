"""The interpreter's own C compiler builds an extension module in one call (mbs_models.c_compiler); without
a compiler the caller is told so (CompilerUnavailable), and a file that does not compile gives the
compiler's message; the 'auto' kernel choice follows GEARSIG_AUTO_KERNELS and refuses a value it does not know."""
import importlib.machinery
import importlib.util
import sysconfig

import pytest

from mbs_models import c_compiler
from mbs_models.kernel_cache import has_c_builtins, resolve_backend
from mbs_models.validation import ParameterError

SOURCE = r"""
#include <Python.h>
static PyObject *cube(PyObject *self, PyObject *arg) {
    double x = PyFloat_AsDouble(arg);
    return PyFloat_FromDouble(x * x * x);
}
static PyMethodDef methods[] = {{"cube", cube, METH_O, "x**3"}, {NULL, NULL, 0, NULL}};
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "probe", NULL, -1, methods};
PyMODINIT_FUNC PyInit_probe(void) { return PyModule_Create(&module); }
"""


def _build(tmp_path, text):
    c_file = tmp_path / "probe.c"
    c_file.write_text(text)
    target = tmp_path / ("probe" + importlib.machinery.EXTENSION_SUFFIXES[0])
    c_compiler.build_extension(str(c_file), str(target), ("-ffp-contract=off",))
    return target


def test_a_module_built_in_one_call_imports_and_computes(tmp_path):
    try:
        target = _build(tmp_path, SOURCE)
    except c_compiler.CompilerUnavailable as error:
        pytest.skip(f"no C compiler here: {error}")
    spec = importlib.util.spec_from_file_location("probe", target)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.cube(1.5) == 3.375 and module.cube(-2.0) == -8.0


def test_a_file_that_does_not_compile_gives_the_compilers_message(tmp_path):
    try:
        c_compiler.extension_command("x.c", "x.so")
    except c_compiler.CompilerUnavailable as error:
        pytest.skip(f"no C compiler here: {error}")
    with pytest.raises(RuntimeError, match="(?s)failed .*undeclared_name"):
        _build(tmp_path, SOURCE.replace("x * x * x", "x * undeclared_name"))


def test_no_compiler_is_said_so(monkeypatch):
    real = sysconfig.get_config_var
    monkeypatch.setattr(sysconfig, "get_config_var",
                        lambda name: "no-such-compiler-gearsig -shared" if name == "LDSHARED" else real(name))
    with pytest.raises(c_compiler.CompilerUnavailable, match="no-such-compiler-gearsig"):
        c_compiler.extension_command("x.c", "x.so")


@pytest.mark.parametrize("value, backend", [("python", "python"), ("c", "c"), ("C ", "c")])
def test_auto_takes_the_backend_the_environment_names(monkeypatch, value, backend):
    monkeypatch.setenv("GEARSIG_AUTO_KERNELS", value)
    assert resolve_backend("auto") == backend
    assert resolve_backend("python") == "python" and resolve_backend("none") is None


def test_an_unknown_auto_backend_is_refused_by_name(monkeypatch):
    monkeypatch.setenv("GEARSIG_AUTO_KERNELS", "fortran")
    with pytest.raises(ParameterError, match="GEARSIG_AUTO_KERNELS.*fortran.*'numba', 'c' or 'python'"):
        resolve_backend("auto")


def test_only_numba_and_c_take_the_c_builtins():
    assert has_c_builtins("numba") and has_c_builtins("c")
    assert not has_c_builtins("python") and not has_c_builtins(None)
