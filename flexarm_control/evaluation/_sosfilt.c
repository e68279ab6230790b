/*
 * The chattering index's filter recursion in C: scipy.signal.sosfilt's, without its import.
 *
 * flexarm_control/evaluation/highpass.py calls it (and falls back to scipy.signal.sosfilt
 * where this extension was not built). Each second-order section runs in transposed
 * direct form II, section after section for each sample, the recursion scipy's
 * _sosfilt.pyx runs, with the same operations in the same order; built with
 * -ffp-contract=off (no fused multiply-add). test/test_highpass.py compares the two.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_float64_buffer.h"  /* flexarm_plants/, on setup.py's include path */

/* sosfilt(sos, x, zi): filter x (1-D) in place from the state zi (sections x 2), which
 * ends as the final state; sos is (sections x 6), each row b0 b1 b2 a0 a1 a2 with a0 = 1. */
static PyObject *sosfilt(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer sos_view, x_view, zi_view;
    PyObject *result = NULL;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "sosfilt takes 3 arguments (sos, x, zi)");
        return NULL;
    }
    if (get_float64_buffer(args[0], &sos_view, 2, 0, "sos") < 0)
        return NULL;
    if (get_float64_buffer(args[1], &x_view, 1, 1, "x") < 0) {
        PyBuffer_Release(&sos_view);
        return NULL;
    }
    if (get_float64_buffer(args[2], &zi_view, 2, 1, "zi") < 0) {
        PyBuffer_Release(&x_view);
        PyBuffer_Release(&sos_view);
        return NULL;
    }
    {
        const Py_ssize_t sections = sos_view.shape[0], n = x_view.shape[0];
        if (sos_view.shape[1] != 6 || zi_view.shape[0] != sections || zi_view.shape[1] != 2) {
            PyErr_SetString(PyExc_ValueError,
                            "sosfilt: sos must be (sections, 6) and zi (sections, 2)");
            goto done;
        }
        const double *sos = sos_view.buf;
        double *x = x_view.buf, *zi = zi_view.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < n; k++) {
            double x_cur = x[k];
            for (Py_ssize_t s = 0; s < sections; s++) {
                const double *c = sos + 6 * s;
                double *z = zi + 2 * s;
                const double x_new = c[0] * x_cur + z[0];
                z[0] = c[1] * x_cur - c[4] * x_new + z[1];
                z[1] = c[2] * x_cur - c[5] * x_new;
                x_cur = x_new;
            }
            x[k] = x_cur;
        }
        Py_END_ALLOW_THREADS
    }
    result = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&zi_view);
    PyBuffer_Release(&x_view);
    PyBuffer_Release(&sos_view);
    return result;
}

static PyMethodDef methods[] = {
    {"sosfilt", (PyCFunction)(void (*)(void))sosfilt, METH_FASTCALL,
     "Second-order sections over a 1-D float64 array, in place (highpass.sosfilt)."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_sosfilt", "flexarm's compiled filter recursion.", -1, methods
};

PyMODINIT_FUNC PyInit__sosfilt(void)
{
    return PyModule_Create(&module);
}
