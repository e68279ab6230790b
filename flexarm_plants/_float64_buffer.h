/*
 * A C-contiguous float64 array of a given rank from a Python object (the buffer protocol):
 * what the compiled kernels take numpy arrays as. Shared by flexarm_plants/_kernels.c and
 * flexarm_control/evaluation/_sosfilt.c.
 */
#ifndef FLEXARM_FLOAT64_BUFFER_H
#define FLEXARM_FLOAT64_BUFFER_H

#include <Python.h>
#include <string.h>

/* Fill view with obj's buffer; on a wrong kind of array raise ValueError naming it, -1. */
static int get_float64_buffer(PyObject *obj, Py_buffer *view, int ndim, int writable,
                              const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->ndim != ndim || view->itemsize != 8 || view->format == NULL ||
            strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous %d-D float64 array",
                     name, ndim);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

#endif
