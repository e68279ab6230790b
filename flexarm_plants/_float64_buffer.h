/*
 * A C-contiguous float64 (or int64) array of a given rank from a Python object (the buffer
 * protocol): what the compiled kernels take numpy arrays as. Shared by
 * flexarm_plants/_kernels.c, flexarm_control/evaluation/_sosfilt.c and _nearest_segment.c
 * (static inline: a file that uses one of them has no warning for the others).
 */
#ifndef FLEXARM_FLOAT64_BUFFER_H
#define FLEXARM_FLOAT64_BUFFER_H

#include <Python.h>
#include <string.h>

/* Fill view with obj's C-contiguous buffer of ndim dimensions and 8-byte items whose format
 * is format or also_format (NULL: none); on a wrong kind of array raise ValueError naming it
 * as a type_name array, -1. */
static inline int get_8_byte_buffer(PyObject *obj, Py_buffer *view, int ndim, int writable,
                                    const char *format, const char *also_format,
                                    const char *type_name, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->ndim != ndim || view->itemsize != 8 || view->format == NULL ||
            (strcmp(view->format, format) != 0 &&
             (also_format == NULL || strcmp(view->format, also_format) != 0))) {
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous %d-D %s array", name, ndim,
                     type_name);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* A float64 array (numpy's "d"). */
static inline int get_float64_buffer(PyObject *obj, Py_buffer *view, int ndim, int writable,
                                     const char *name)
{
    return get_8_byte_buffer(obj, view, ndim, writable, "d", NULL, "float64", name);
}

/* An int64 array (numpy's "l" on LP64 platforms, "q" where long is 32 bits). */
static inline int get_int64_buffer(PyObject *obj, Py_buffer *view, int ndim, int writable,
                                   const char *name)
{
    return get_8_byte_buffer(obj, view, ndim, writable, "l", "q", "int64", name);
}

#endif
