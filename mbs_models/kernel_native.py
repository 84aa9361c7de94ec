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

The translation (:mod:`mbs_models.kernel_c_translation`) is of the generated text itself (:mod:`mbs_models.codegen`: straight-line float arithmetic,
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
from .kernel_c_translation import Unsupported, translate  # noqa: F401  (Unsupported: the callers' error)

NATIVE_ENVIRONMENT = "GEARSIG_KERNEL_NATIVE"
EXTENSION_NAME = "gearsig_native"


def enabled() -> bool:
    """False when ``GEARSIG_KERNEL_NATIVE`` (or ``GEARSIG_KERNEL_AOT``) is '0', 'off', 'no' or 'false'."""
    off = ("0", "off", "no", "false")
    return os.environ.get(NATIVE_ENVIRONMENT, "1").strip().lower() not in off and kernel_aot.enabled()


# ---------------------------------------------------------------------------------------------------------
# The wrapper: Exudyn's user functions of the flux form
# ---------------------------------------------------------------------------------------------------------

def _module_tail(function: str, doc: str, init: str = "") -> str:
    """The C module's method table (its one function) and init function (``init``: C statements run on the new
    module ``m`` before it is returned)."""
    return (f'static PyMethodDef METHODS[] = {{\n    {{"{function}", {function}, METH_VARARGS, "{doc}"}},\n'
            "    {NULL, NULL, 0, NULL}\n};\n\n"
            f'static struct PyModuleDef MODULE = {{PyModuleDef_HEAD_INIT, "{EXTENSION_NAME}", NULL, -1, METHODS}};'
            f"\n\nPyMODINIT_FUNC PyInit_{EXTENSION_NAME}(void)\n{{\n    PyObject *m = PyModule_Create(&MODULE);\n"
            f"    if (!m) return NULL;\n{init}    return m;\n}}\n")


_WRAPPER = r"""
#define MAXA 8
typedef struct {
    Py_ssize_t size, nruntime, narrays;
    double runtime[64];
    Py_buffer buffers[MAXA];
    double *data[MAXA];
    Py_ssize_t n1[MAXA], len[MAXA];
    int matrix;             /* index of the Jacobian's array */
    PyObject *watch, *fill, *container, *matrix_object, *last;
    long period, counter;
} Bound;

static const char *BOUND = "gearsig_native.bound";

static void bound_free(PyObject *capsule)
{
    Bound *b = (Bound *)PyCapsule_GetPointer(capsule, BOUND);
    if (!b) return;
    for (Py_ssize_t k = 0; k < b->narrays; k++) PyBuffer_Release(&b->buffers[k]);
    Py_XDECREF(b->watch); Py_XDECREF(b->fill); Py_XDECREF(b->container); Py_XDECREF(b->matrix_object);
    Py_XDECREF(b->last);
    PyMem_Free(b);
}

static int read_vector(PyObject *v, double *x, Py_ssize_t n)
{
    if (PyList_CheckExact(v) && PyList_GET_SIZE(v) == n) {
        for (Py_ssize_t i = 0; i < n; i++) {
            PyObject *e = PyList_GET_ITEM(v, i);
            x[i] = PyFloat_CheckExact(e) ? PyFloat_AS_DOUBLE(e) : PyFloat_AsDouble(e);
        }
    } else {
        PyObject *s = PySequence_Fast(v, "gearsig native kernel: coordinates must be a sequence");
        if (!s) return -1;
        if (PySequence_Fast_GET_SIZE(s) != n) {
            PyErr_Format(PyExc_ValueError, "gearsig native kernel: %zd coordinates, expected %zd",
                         PySequence_Fast_GET_SIZE(s), n);
            Py_DECREF(s);
            return -1;
        }
        PyObject **items = PySequence_Fast_ITEMS(s);
        for (Py_ssize_t i = 0; i < n; i++) x[i] = PyFloat_AsDouble(items[i]);
        Py_DECREF(s);
    }
    return PyErr_Occurred() ? -1 : 0;
}

/* the kernels' scalar arguments: t, q, q_t (then f_ode2, f_ode2_t for the Jacobian), the runtime floats */
static void force_values(Bound *b, double *x, double *out)
{
    for (Py_ssize_t k = 0; k < b->nruntime; k++) x[1 + 2 * SIZE + k] = b->runtime[k];
    k_force(x, b->data, b->n1, b->len, out);
}

/* forceUserFunction(mbs, t, item, q, q_t) -> tuple of the size generalized forces */
static PyObject *force_function(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Bound *b = (Bound *)PyCapsule_GetPointer(self, BOUND);
    if (!b) return NULL;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "forceUserFunction(mbs, t, item, q, q_t) takes 5 arguments");
        return NULL;
    }
    double x[1 + 2 * SIZE + 64], out[SIZE];
    x[0] = PyFloat_AsDouble(args[1]);
    if (x[0] == -1.0 && PyErr_Occurred()) return NULL;
    if (read_vector(args[3], x + 1, SIZE) < 0 || read_vector(args[4], x + 1 + SIZE, SIZE) < 0) return NULL;
    force_values(b, x, out);
    /* The tuple of the previous call, when nobody but this function holds it or its floats any more (Exudyn
       has read it into its vector and let it go), takes the new values in place: no object is allocated.
       Nothing can see the change; anything still holding it gets a new tuple instead. */
    PyObject *r = b->last;
    if (r && Py_REFCNT(r) == 1) {
        int own = 1;
        for (Py_ssize_t i = 0; i < SIZE && own; i++) {
            PyObject *f = PyTuple_GET_ITEM(r, i);
            own = PyFloat_CheckExact(f) && Py_REFCNT(f) == 1;
        }
        if (own) {
            for (Py_ssize_t i = 0; i < SIZE; i++) ((PyFloatObject *)PyTuple_GET_ITEM(r, i))->ob_fval = out[i];
            Py_INCREF(r);
            return r;
        }
    }
    r = PyTuple_New(SIZE);
    if (!r) return NULL;
    for (Py_ssize_t i = 0; i < SIZE; i++) {
        PyObject *f = PyFloat_FromDouble(out[i]);
        if (!f) { Py_DECREF(r); return NULL; }
        PyTuple_SET_ITEM(r, i, f);
    }
    Py_XDECREF(b->last);
    b->last = r;
    Py_INCREF(r);
    return r;
}

/* The Jacobian at x (t, q, q_t, f_ode2, f_ode2_t filled): the watchdog when due (``mbs``, or ``system(context)``
   when ``mbs`` is NULL: the C++ tier makes the system's Python object only then), the kernel, and the container
   (or the array) as a new reference; NULL with an exception set when the watchdog raises. */
static PyObject *jacobian_values(Bound *b, double *x, PyObject *mbs, PyObject *(*system)(const void *),
                                 const void *context)
{
    if (--b->counter <= 0) {
        b->counter = b->period;
        if (b->watch != Py_None) {
            PyObject *owned = NULL;
            if (!mbs) {
                owned = mbs = system(context);
                if (!mbs) return NULL;
            }
            PyObject *t = PyFloat_FromDouble(x[0]);
            PyObject *r = t ? PyObject_CallFunctionObjArgs(b->watch, mbs, t, NULL) : NULL;
            Py_XDECREF(t);
            Py_XDECREF(owned);
            if (!r) return NULL;
            Py_DECREF(r);
        }
    }
    double dummy[1];
    for (Py_ssize_t k = 0; k < b->nruntime; k++) x[3 + 2 * SIZE + k] = b->runtime[k];
    k_jacobian(x, b->data, b->n1, b->len, dummy);
    if (b->container == Py_None) {
        Py_INCREF(b->matrix_object);
        return b->matrix_object;
    }
    PyObject *r = PyObject_CallFunctionObjArgs(b->fill, b->matrix_object, Py_True, NULL);
    if (!r) return NULL;
    Py_DECREF(r);
    Py_INCREF(b->container);
    return b->container;
}

/* jacobianUserFunction(mbs, t, item, q, q_t, f_ode2, f_ode2_t) -> the container (or the array), filled */
static PyObject *jacobian_function(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Bound *b = (Bound *)PyCapsule_GetPointer(self, BOUND);
    if (!b) return NULL;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError,
                        "jacobianUserFunction(mbs, t, item, q, q_t, f_ode2, f_ode2_t) takes 7 arguments");
        return NULL;
    }
    double x[3 + 2 * SIZE + 64];
    x[0] = PyFloat_AsDouble(args[1]);
    if (read_vector(args[3], x + 1, SIZE) < 0 || read_vector(args[4], x + 1 + SIZE, SIZE) < 0) return NULL;
    x[1 + 2 * SIZE] = PyFloat_AsDouble(args[5]);
    x[2 + 2 * SIZE] = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) return NULL;
    return jacobian_values(b, x, args[0], NULL, NULL);
}

/* The C++ tier's entry points (mbs_models.kernel_cpp): the same bodies on plain arrays, for functions that
   Exudyn calls without entering Python. The force touches no Python object. */
static void entry_force(void *bound, double t, const double *q, const double *q_t, double *out)
{
    double x[1 + 2 * SIZE + 64];
    x[0] = t;
    memcpy(x + 1, q, SIZE * sizeof(double));
    memcpy(x + 1 + SIZE, q_t, SIZE * sizeof(double));
    force_values((Bound *)bound, x, out);
}

static PyObject *entry_jacobian(void *bound, PyObject *(*system)(const void *), const void *context, double t,
                                const double *q, const double *q_t, double f_ode2, double f_ode2_t)
{
    double x[3 + 2 * SIZE + 64];
    x[0] = t;
    memcpy(x + 1, q, SIZE * sizeof(double));
    memcpy(x + 1 + SIZE, q_t, SIZE * sizeof(double));
    x[1 + 2 * SIZE] = f_ode2;
    x[2 + 2 * SIZE] = f_ode2_t;
    return jacobian_values((Bound *)bound, x, NULL, system, context);
}

/* the table the C++ tier reads from the module's capsule ``cpp_entry`` (layout: mbs_models.kernel_cpp) */
typedef struct {
    int version, size;
    void (*force)(void *, double, const double *, const double *, double *);
    PyObject *(*jacobian)(void *, PyObject *(*)(const void *), const void *, double, const double *,
                          const double *, double, double);
} Entry;
static Entry ENTRY = {1, SIZE, entry_force, entry_jacobian};

static PyMethodDef FORCE_DEF = {"force_function", (PyCFunction)(void (*)(void))force_function, METH_FASTCALL,
                                "forceUserFunction(mbs, t, item, q, q_t) of the flux form (compiled)"};
static PyMethodDef JACOBIAN_DEF = {"jacobian_function", (PyCFunction)(void (*)(void))jacobian_function,
                                   METH_FASTCALL,
                                   "jacobianUserFunction(mbs, t, item, q, q_t, f_ode2, f_ode2_t) (compiled)"};

/* user_functions(runtime, arrays, matrix, watch, period, fill, container) -> (force, jacobian) */
static PyObject *user_functions(PyObject *module, PyObject *args)
{
    PyObject *runtime, *arrays, *matrix, *watch, *fill, *container;
    long period;
    if (!PyArg_ParseTuple(args, "O!O!OOlOO", &PyTuple_Type, &runtime, &PyTuple_Type, &arrays, &matrix, &watch,
                          &period, &fill, &container))
        return NULL;
    Py_ssize_t nr = PyTuple_GET_SIZE(runtime), na = PyTuple_GET_SIZE(arrays);
    if (nr != NRUNTIME || na + 1 > MAXA || na != NARRAYS - 1) {
        PyErr_Format(PyExc_ValueError, "gearsig native kernel: %zd runtime floats and %zd arrays, expected %d and %d",
                     nr, na, NRUNTIME, NARRAYS - 1);
        return NULL;
    }
    Bound *b = (Bound *)PyMem_Calloc(1, sizeof(Bound));
    if (!b) return PyErr_NoMemory();
    b->size = SIZE; b->nruntime = nr; b->period = period > 0 ? period : 1; b->counter = b->period;
    for (Py_ssize_t k = 0; k < nr; k++) {
        b->runtime[k] = PyFloat_AsDouble(PyTuple_GET_ITEM(runtime, k));
        if (PyErr_Occurred()) { PyMem_Free(b); return NULL; }
    }
    PyObject *capsule = PyCapsule_New(b, BOUND, bound_free);
    if (!capsule) { PyMem_Free(b); return NULL; }
    for (Py_ssize_t k = 0; k <= na; k++) {
        PyObject *arr = k < na ? PyTuple_GET_ITEM(arrays, k) : matrix;
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE | PyBUF_FORMAT;
        if (PyObject_GetBuffer(arr, &b->buffers[k], flags) < 0) { Py_DECREF(capsule); return NULL; }
        b->narrays = k + 1;
        Py_buffer *v = &b->buffers[k];
        if (v->itemsize != 8 || !v->format || strcmp(v->format, "d") != 0) {
            PyErr_SetString(PyExc_TypeError, "gearsig native kernel: arrays must be C-contiguous float64");
            Py_DECREF(capsule);
            return NULL;
        }
        b->data[k] = (double *)v->buf;
        b->len[k] = v->len / 8;
        b->n1[k] = v->ndim >= 2 ? v->shape[1] : b->len[k];
    }
    if (b->len[na] != (Py_ssize_t)SIZE * SIZE || b->n1[na] != SIZE) {
        PyErr_Format(PyExc_ValueError, "gearsig native kernel: the Jacobian must be %d x %d", SIZE, SIZE);
        Py_DECREF(capsule);
        return NULL;
    }
    b->matrix = (int)na;
    Py_INCREF(watch); b->watch = watch;
    Py_INCREF(fill); b->fill = fill;
    Py_INCREF(container); b->container = container;
    Py_INCREF(matrix); b->matrix_object = matrix;
    PyObject *f = PyCFunction_New(&FORCE_DEF, capsule);
    PyObject *j = f ? PyCFunction_New(&JACOBIAN_DEF, capsule) : NULL;
    Py_DECREF(capsule);
    if (!j) { Py_XDECREF(f); return NULL; }
    return Py_BuildValue("(NN)", f, j);
}

""" + _module_tail("user_functions", "user_functions(runtime, arrays, matrix, watch, period, fill, container)"
                                   " -> (force, jacobian)",
                   '    if (PyModule_AddObject(m, "cpp_entry", PyCapsule_New(&ENTRY, "gearsig_native.entry", NULL)) < 0) {\n'
                   "        Py_DECREF(m);\n        return NULL;\n    }\n")


# A torsional stage's Jacobian (mbs_models.kernels.stage_source, no T_em) takes (t, q, f_ode2, f_ode2_t, Ω_c,
# Ω_r, J): called from the flux form's layout (t, q, q_t, f_ode2, f_ode2_t, the runtime floats: the force's
# NFORCE first, then the Jacobian's)
_STAGE_JACOBIAN = r"""
static void k_jacobian(const double *x, double *const *a, const Py_ssize_t *n1, const Py_ssize_t *len, double *out)
{
    double y[3 + SIZE + NRUNTIME];
    y[0] = x[0];
    for (int i = 0; i < SIZE; i++) y[1 + i] = x[1 + i];
    y[1 + SIZE] = x[1 + 2 * SIZE];
    y[2 + SIZE] = x[2 + 2 * SIZE];
    for (int k = 0; k < NRUNTIME - NFORCE; k++) y[3 + SIZE + k] = x[3 + 2 * SIZE + NFORCE + k];
    k_stage_jacobian(y, a, n1, len, out);
}
"""


def flux_form_c_source(source: str, size: int, runtime: int, arrays: int, stage_jacobian: int | None = None) -> str:
    """The whole C module of a flux-form kernel text (:func:`mbs_models.kernels.flux_form_source`) with
    ``size`` coordinates, ``runtime`` trailing floats and ``arrays`` 1-D arrays before the Jacobian; or of a
    stage's text without T_em whose Jacobian takes the torsional stage's arguments (``stage_jacobian``: how many
    of the ``runtime`` floats are the Jacobian's own, after the force's)."""
    if runtime > 64:
        raise Unsupported(f"{runtime} runtime floats (at most 64)")
    if stage_jacobian is None:
        arity = {"force": (1 + 2 * size + runtime, (1,) * arrays),
                 "jacobian": (3 + 2 * size + runtime, (1,) * arrays + (2,))}
        kernels, returns = translate(source, arity)
    else:
        arity = {"force": (1 + 2 * size + runtime - stage_jacobian, (1,) * arrays),
                 "jacobian": (3 + size + stage_jacobian, (1,) * arrays + (2,))}
        kernels, returns = translate(source, arity, {"jacobian": "stage_jacobian"})
    if returns["force"] != size:
        raise Unsupported(f"force returns {returns['force']} values, expected {size}")
    head = ("/* Generated by gearsig from a kernel text (mbs_models.kernel_native); do not edit. */\n"
            "#define PY_SSIZE_T_CLEAN\n#include <Python.h>\n#include <math.h>\n#include <string.h>\n"
            f"#define SIZE {size}\n#define NRUNTIME {runtime}\n#define NARRAYS {arrays + 1}\n")
    if stage_jacobian is None:
        return head + "\n" + kernels + _WRAPPER
    return head + f"#define NFORCE {runtime - stage_jacobian}\n\n" + kernels + _STAGE_JACOBIAN + _WRAPPER


_ROWS_WRAPPER = r"""
/* a read-only float64 view of o with the given shape (strides as they are: views of recorded arrays serve) */
static int view_of(PyObject *o, Py_buffer *v, int ndim, Py_ssize_t rows, Py_ssize_t columns, const char *what)
{
    if (PyObject_GetBuffer(o, v, PyBUF_RECORDS_RO) < 0) return -1;
    if (v->itemsize != 8 || !v->format || strcmp(v->format, "d") != 0 || v->ndim != ndim
        || (rows >= 0 && v->shape[0] != rows) || (ndim == 2 && v->shape[1] != columns)) {
        PyErr_Format(PyExc_ValueError, "gearsig native history: %s must be a float64 array of %d dimension(s), "
                     "%zd rows and %zd columns", what, ndim, rows, columns);
        PyBuffer_Release(v);
        return -1;
    }
    return 0;
}

#define AT(b, i, j) (*(const double *)((const char *)(b).buf + (i) * (b).strides[0] + (j) * (b).strides[1]))

/* rows(t, q, v, runtime, out[, start, stop]): history(t[i], q[i], v[i], runtime) for every sample i (of
   start <= i < stop), its value j into out[j / GROUP][i][j % GROUP] (out: C-contiguous, NOUT / GROUP blocks
   of samples x GROUP); the GIL is released meanwhile, so threads may share the samples */
static PyObject *rows(PyObject *module, PyObject *args)
{
    PyObject *t, *q, *v, *runtime, *out;
    Py_ssize_t start = 0, stop = PY_SSIZE_T_MAX;
    if (!PyArg_ParseTuple(args, "OOOO!O|nn", &t, &q, &v, &PyTuple_Type, &runtime, &out, &start, &stop))
        return NULL;
    if (PyTuple_GET_SIZE(runtime) != NRUNTIME) {
        PyErr_Format(PyExc_ValueError, "gearsig native history: %zd runtime floats, expected %d",
                     PyTuple_GET_SIZE(runtime), NRUNTIME);
        return NULL;
    }
    double x[1 + QSIZE + VSIZE + NRUNTIME + 1];
    for (Py_ssize_t k = 0; k < NRUNTIME; k++) {
        x[1 + QSIZE + VSIZE + k] = PyFloat_AsDouble(PyTuple_GET_ITEM(runtime, k));
        if (PyErr_Occurred()) return NULL;
    }
    Py_buffer bt, bq, bv, bo;
    if (view_of(t, &bt, 1, -1, 1, "t") < 0) return NULL;
    Py_ssize_t n = bt.shape[0];
    if (view_of(q, &bq, 2, n, QSIZE, "q") < 0) { PyBuffer_Release(&bt); return NULL; }
    if (view_of(v, &bv, 2, n, VSIZE, "v") < 0) { PyBuffer_Release(&bt); PyBuffer_Release(&bq); return NULL; }
    if (PyObject_GetBuffer(out, &bo, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE | PyBUF_FORMAT) < 0) {
        PyBuffer_Release(&bt); PyBuffer_Release(&bq); PyBuffer_Release(&bv);
        return NULL;
    }
    if (bo.itemsize != 8 || strcmp(bo.format ? bo.format : "", "d") != 0 || bo.len != n * NOUT * 8) {
        PyErr_Format(PyExc_ValueError, "gearsig native history: out must be a C-contiguous float64 array of "
                     "%d x %zd x %d", NOUT / GROUP, n, GROUP);
        PyBuffer_Release(&bo); PyBuffer_Release(&bt); PyBuffer_Release(&bq); PyBuffer_Release(&bv);
        return NULL;
    }
    double *oo = (double *)bo.buf, value[NOUT];
    if (start < 0) start = 0;
    if (stop > n) stop = n;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = start; i < stop; i++) {
        x[0] = *(const double *)((const char *)bt.buf + i * bt.strides[0]);
        for (Py_ssize_t j = 0; j < QSIZE; j++) x[1 + j] = AT(bq, i, j);
        for (Py_ssize_t j = 0; j < VSIZE; j++) x[1 + QSIZE + j] = AT(bv, i, j);
        k_history(x, NULL, NULL, NULL, value);
        for (Py_ssize_t j = 0; j < NOUT; j++) oo[(j / GROUP) * n * GROUP + i * GROUP + j % GROUP] = value[j];
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&bt); PyBuffer_Release(&bq); PyBuffer_Release(&bv); PyBuffer_Release(&bo);
    Py_RETURN_NONE;
}

""" + _module_tail("rows", "rows(t, q, v, runtime, out[, start, stop]): the history kernel at every sample")


def history_c_source(source: str, sizes: tuple[int, int], runtime: int, group: int) -> str:
    """The whole C module of a history kernel text (``history(t, q.., v.., *runtime)`` → a tuple of
    ``group``-long runs, one a quantity; :func:`mbs_models.kernels.torsional_history_source`,
    :func:`electrical.machine_kernel.machine_history_source`) with ``sizes`` = (number of q, number of v):
    ``rows(t, q, v, runtime, out)`` evaluates it at every sample (t: samples, q and v: samples × their number,
    any strides), each quantity into its own samples × ``group`` block of ``out`` (quantities × samples ×
    group)."""
    nq, nv = sizes
    kernels, returns = translate(source, {"history": 1 + nq + nv + runtime})
    if not returns["history"] or returns["history"] % group:
        raise Unsupported(f"history returns {returns['history']} values, not runs of {group}")
    head = ("/* Generated by gearsig from a kernel text (mbs_models.kernel_native); do not edit. */\n"
            "#define PY_SSIZE_T_CLEAN\n#include <Python.h>\n#include <math.h>\n#include <string.h>\n"
            f"#define QSIZE {nq}\n#define VSIZE {nv}\n#define NRUNTIME {runtime}\n#define NOUT {returns['history']}\n"
            f"#define GROUP {group}\n\n")
    return head + kernels + _ROWS_WRAPPER


def history_rows(source: str, sizes: tuple[int, int], runtime: int, group: int) -> Callable | None:
    """``rows(t, q, v, runtime, out)`` of the history kernel text ``source`` (:func:`history_c_source`),
    compiled once into the kernel cache; None when this path is off or unavailable."""
    from . import kernel_cache
    name = _module_name(source, _ROWS_WRAPPER, (sizes, runtime, group))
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
    wrapper = _WRAPPER if stage_jacobian is None else _STAGE_JACOBIAN + _WRAPPER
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
