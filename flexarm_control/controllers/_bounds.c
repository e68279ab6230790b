/*
 * The laws' per-sample bound checks in C (flexarm_control/controllers/base.py).
 *
 * Each function answers "all within?" for the common case, exact floats in tuples, with
 * the comparisons Python makes (-bound <= value <= bound, false for NaN). Anything else
 * (an int, a list, a value outside) gets the answer "ask Python": base.py then runs its
 * own loop, which raises the error naming the input, so the messages and the semantics
 * for every other type stay Python's.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

static int within(PyObject *value, double bound)
{
    if (!PyFloat_CheckExact(value))
        return 0;
    const double x = PyFloat_AS_DOUBLE(value);
    return -bound <= x && x <= bound;
}

/* inputs_within(reference, measurement, plan, reference_type, measurement_type): plan is a
   tuple of (from_reference, index, bound) triples of (bool, int, float) naming fields of
   the two named tuples by position; True if both are exactly of their types and every
   named field is an exact float within its bound, else False (base.py checks again in
   Python, by attribute name). */
static PyObject *inputs_within(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "inputs_within takes 5 arguments");
        return NULL;
    }
    PyObject *reference = args[0], *measurement = args[1], *plan = args[2];
    if ((PyObject *)Py_TYPE(reference) != args[3] || (PyObject *)Py_TYPE(measurement) != args[4]
            || !PyTuple_Check(reference) || !PyTuple_Check(measurement) || !PyTuple_Check(plan))
        Py_RETURN_FALSE;
    const Py_ssize_t n = PyTuple_GET_SIZE(plan);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *check = PyTuple_GET_ITEM(plan, i);
        if (!PyTuple_Check(check) || PyTuple_GET_SIZE(check) != 3)
            Py_RETURN_FALSE;
        PyObject *source = PyTuple_GET_ITEM(check, 0) == Py_True ? reference : measurement;
        const Py_ssize_t index = PyLong_AsSsize_t(PyTuple_GET_ITEM(check, 1));
        PyObject *bound = PyTuple_GET_ITEM(check, 2);
        if (index < 0 || index >= PyTuple_GET_SIZE(source) || !PyFloat_CheckExact(bound)) {
            PyErr_Clear();
            Py_RETURN_FALSE;
        }
        if (!within(PyTuple_GET_ITEM(source, index), PyFloat_AS_DOUBLE(bound)))
            Py_RETURN_FALSE;
    }
    Py_RETURN_TRUE;
}

/* all_within(values, bound): True if values is a tuple of exact floats, each within
   +-bound (a float), else False (base.py checks again in Python). */
static PyObject *all_within(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "all_within takes 2 arguments");
        return NULL;
    }
    PyObject *values = args[0];
    if (!PyTuple_Check(values) || !PyFloat_CheckExact(args[1]))
        Py_RETURN_FALSE;
    const double bound = PyFloat_AS_DOUBLE(args[1]);
    const Py_ssize_t n = PyTuple_GET_SIZE(values);
    for (Py_ssize_t i = 0; i < n; i++)
        if (!within(PyTuple_GET_ITEM(values, i), bound))
            Py_RETURN_FALSE;
    Py_RETURN_TRUE;
}

static PyMethodDef methods[] = {
    {"inputs_within", (PyCFunction)(void (*)(void))inputs_within, METH_FASTCALL,
     "Whether a law's inputs are exact floats within their bounds (else ask Python)."},
    {"all_within", (PyCFunction)(void (*)(void))all_within, METH_FASTCALL,
     "Whether a tuple of exact floats lies within +-bound (else ask Python)."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_bounds", "flexarm's compiled law bound checks.", -1, methods,
    NULL, NULL, NULL, NULL
};

PyMODINIT_FUNC PyInit__bounds(void)
{
    return PyModule_Create(&module);
}
