"""The C text of the native modules (:mod:`mbs_models.kernel_native` builds, loads and binds them): the
translated kernel text (:mod:`mbs_models.kernel_c_translation`) with a wrapper around it, the connectors' user
functions of the flux form, the parallel pairs and a stage (:func:`flux_form_c_source`; a torsional stage's
Jacobian through :data:`STAGE_JACOBIAN_ADAPTER`), or the post-processing's per-sample rows
(:func:`history_c_source`). The wrappers' text is part of each module's name (its hash), so a change here
builds the modules again."""
from __future__ import annotations

from .kernel_c_translation import Unsupported, translate

EXTENSION_NAME = "gearsig_native"


# ---------------------------------------------------------------------------------------------------------
# The wrapper: Exudyn's user functions of the flux form
# ---------------------------------------------------------------------------------------------------------

def module_tail(function: str, doc: str, init: str = "") -> str:
    """The C module's method table (its one function) and init function (``init``: C statements run on the new
    module ``m`` before it is returned)."""
    return (f'static PyMethodDef METHODS[] = {{\n    {{"{function}", {function}, METH_VARARGS, "{doc}"}},\n'
            "    {NULL, NULL, 0, NULL}\n};\n\n"
            f'static struct PyModuleDef MODULE = {{PyModuleDef_HEAD_INIT, "{EXTENSION_NAME}", NULL, -1, METHODS}};'
            f"\n\nPyMODINIT_FUNC PyInit_{EXTENSION_NAME}(void)\n{{\n    PyObject *m = PyModule_Create(&MODULE);\n"
            f"    if (!m) return NULL;\n{init}    return m;\n}}\n")


USER_FUNCTIONS_WRAPPER = r"""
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

""" + module_tail("user_functions", "user_functions(runtime, arrays, matrix, watch, period, fill, container)"
                                   " -> (force, jacobian)",
                   '    if (PyModule_AddObject(m, "cpp_entry", PyCapsule_New(&ENTRY, "gearsig_native.entry", NULL)) < 0) {\n'
                   "        Py_DECREF(m);\n        return NULL;\n    }\n")


# A torsional stage's Jacobian (mbs_models.kernels.stage_source, no T_em) takes (t, q, f_ode2, f_ode2_t, Ω_c,
# Ω_r, J): called from the flux form's layout (t, q, q_t, f_ode2, f_ode2_t, the runtime floats: the force's
# NFORCE first, then the Jacobian's)
STAGE_JACOBIAN_ADAPTER = r"""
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
        return head + "\n" + kernels + USER_FUNCTIONS_WRAPPER
    return head + f"#define NFORCE {runtime - stage_jacobian}\n\n" + kernels + STAGE_JACOBIAN_ADAPTER + USER_FUNCTIONS_WRAPPER


ROWS_WRAPPER = r"""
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

""" + module_tail("rows", "rows(t, q, v, runtime, out[, start, stop]): the history kernel at every sample")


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
    return head + kernels + ROWS_WRAPPER
