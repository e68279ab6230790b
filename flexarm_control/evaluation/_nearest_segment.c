/*
 * The path error's search in C: for every point, the nearest segment of a polyline.
 *
 * flexarm_control/evaluation/path_error.py calls it (and falls back to its k-d tree search,
 * scipy.spatial's, where this extension was not built). The segments are binned on a
 * uniform grid (each in every cell its bounding box touches); a point's search visits the
 * cells ring by ring around its own and stops once the nearest segment found is nearer than
 * anything outside the rings visited can be. The result is the exact minimum over all
 * segments, as the k-d tree search certifies it, without importing scipy.spatial (0.5 s a
 * process): the flywheel study's circle (4,501 points, 4,000 segments) takes 4.0 ms, the
 * k-d tree search 42 ms (2026-12-22, this machine).
 *
 * A point-segment distance is computed with the operations, in the order, of
 * path_error.py's numpy code (built with -ffp-contract=off: no fused multiply-add), so the
 * two give the same distances; test/test_path_error.py compares them.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdlib.h>

#include "_float64_buffer.h"  /* flexarm_plants/, on setup.py's include path */

/* At most this many cell entries per segment (plus one per cell): long segments that would
 * span more make the grid coarser instead (memory stays linear in the segment count). */
#define ENTRIES_PER_SEGMENT 16

typedef struct {
    int dim;                   /* 2 or 3 */
    Py_ssize_t count;          /* segments */
    const double *start, *delta, *length_sq, *end;  /* end: 2-D only */
    double lo[3], h;           /* grid origin and cell size */
    Py_ssize_t n[3];           /* cells per axis (1 on an unused third axis) */
    Py_ssize_t *first;         /* CSR: cell c holds index[first[c] .. first[c + 1]) */
    Py_ssize_t *index;
    double slack;              /* rounding allowance of the stopping bound */
} Grid;

static Py_ssize_t cell_of(const Grid *g, int axis, double x)
{
    double c = floor((x - g->lo[axis]) / g->h);
    if (!(c >= 0.0))  /* also NaN */
        return 0;
    if (c > (double)(g->n[axis] - 1))
        return g->n[axis] - 1;
    return (Py_ssize_t)c;
}

/* The cell range [from, to] per axis of segment s's bounding box. */
static void segment_cells(const Grid *g, Py_ssize_t s, Py_ssize_t *from, Py_ssize_t *to)
{
    for (int a = 0; a < 3; a++) {
        if (a >= g->dim) {
            from[a] = to[a] = 0;
            continue;
        }
        const double x0 = g->start[g->dim * s + a];
        const double x1 = x0 + g->delta[g->dim * s + a];
        from[a] = cell_of(g, a, x0 < x1 ? x0 : x1);
        to[a] = cell_of(g, a, x0 < x1 ? x1 : x0);
    }
}

static double entries_at(Grid *g, double h, const double *extent)
{
    const double most = 2.0 * (double)g->count + 16.0;  /* cells */
    double cells = 1.0, entries = 0.0;
    g->h = h;
    for (int a = 0; a < g->dim; a++)
        cells *= floor(extent[a] / h) + 1.0;
    if (cells > most)  /* before any conversion to an integer could overflow */
        return INFINITY;
    for (int a = 0; a < 3; a++)
        g->n[a] = a < g->dim ? (Py_ssize_t)floor(extent[a] / h) + 1 : 1;
    for (Py_ssize_t s = 0; s < g->count; s++) {
        Py_ssize_t from[3], to[3];
        segment_cells(g, s, from, to);
        entries += (double)(to[0] - from[0] + 1) * (double)(to[1] - from[1] + 1) *
                   (double)(to[2] - from[2] + 1);
    }
    return entries + cells;
}

/* Bin the segments; 0, or -1 with MemoryError set. */
static int build_grid(Grid *g)
{
    double hi[3] = {0.0, 0.0, 0.0}, extent[3] = {0.0, 0.0, 0.0}, mean_length = 0.0,
           scale = 0.0;
    for (int a = 0; a < 3; a++)
        g->lo[a] = 0.0;
    for (int a = 0; a < g->dim; a++) {
        g->lo[a] = INFINITY;
        hi[a] = -INFINITY;
    }
    for (Py_ssize_t s = 0; s < g->count; s++) {
        for (int a = 0; a < g->dim; a++) {
            const double x0 = g->start[g->dim * s + a];
            const double x1 = x0 + g->delta[g->dim * s + a];
            const double small = x0 < x1 ? x0 : x1, large = x0 < x1 ? x1 : x0;
            if (small < g->lo[a])
                g->lo[a] = small;
            if (large > hi[a])
                hi[a] = large;
        }
        mean_length += sqrt(g->length_sq[s]);
    }
    mean_length /= (double)g->count;
    for (int a = 0; a < g->dim; a++) {
        extent[a] = hi[a] - g->lo[a];
        scale = fmax(scale, fmax(fabs(g->lo[a]), fabs(hi[a])));
    }
    /* Cells about twice the mean segment, at most 2 per segment; coarser while long
     * segments would need more than ENTRIES_PER_SEGMENT entries each. */
    double h = 2.0 * mean_length;
    if (!(h > 0.0))
        h = 1.0;
    const double budget = (double)ENTRIES_PER_SEGMENT * (double)g->count;
    while (entries_at(g, h, extent) > budget + 2.0 * (double)g->count + 16.0)
        h *= 1.5;
    g->slack = 1e-9 * (scale + h);
    const Py_ssize_t cells = g->n[0] * g->n[1] * g->n[2];
    g->first = PyMem_Calloc((size_t)cells + 1, sizeof(Py_ssize_t));
    if (g->first == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (int pass = 0; pass < 2; pass++) {
        for (Py_ssize_t s = 0; s < g->count; s++) {
            Py_ssize_t from[3], to[3];
            segment_cells(g, s, from, to);
            for (Py_ssize_t i = from[0]; i <= to[0]; i++)
                for (Py_ssize_t j = from[1]; j <= to[1]; j++)
                    for (Py_ssize_t k = from[2]; k <= to[2]; k++) {
                        const Py_ssize_t c = (i * g->n[1] + j) * g->n[2] + k;
                        if (pass == 0)
                            g->first[c + 1]++;
                        else
                            g->index[g->first[c]++] = s;
                    }
        }
        if (pass == 0) {
            for (Py_ssize_t c = 0; c < cells; c++)
                g->first[c + 1] += g->first[c];
            g->index = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(g->first[cells] + 1));
            if (g->index == NULL) {
                PyMem_Free(g->first);
                PyErr_NoMemory();
                return -1;
            }
        }
    }
    /* The fill advanced every first[c] to first[c + 1]: shift back. */
    for (Py_ssize_t c = cells; c > 0; c--)
        g->first[c] = g->first[c - 1];
    g->first[0] = 0;
    return 0;
}

/* Distance from p to segment s, its clamped parameter in *t: path_error.py's operations. */
static double segment_distance(const Grid *g, const double *p, Py_ssize_t s, double *t)
{
    const double *start = g->start + g->dim * s, *delta = g->delta + g->dim * s;
    if (g->dim == 2) {
        /* _Polyline.distance_to_segments: t = ((px - sx) dx + (py - sy) dy) / |d|^2,
         * clipped; the foot s + t d (the end vertex itself at t = 1). */
        double u = (p[0] - start[0]) * delta[0];
        u += (p[1] - start[1]) * delta[1];
        u /= g->length_sq[s];
        u = u < 0.0 ? 0.0 : (u > 1.0 ? 1.0 : u);
        double fx, fy;
        if (u == 1.0) {
            fx = g->end[2 * s];
            fy = g->end[2 * s + 1];
        } else {
            fx = u * delta[0] + start[0];
            fy = u * delta[1] + start[1];
        }
        const double ex = p[0] - fx, ey = p[1] - fy;
        *t = u;
        return sqrt(ex * ex + ey * ey);
    }
    /* _Segments.nearest: relative r = p - s, t = (r . d) / |d|^2 clipped, gap r - t d. */
    const double r0 = p[0] - start[0], r1 = p[1] - start[1], r2 = p[2] - start[2];
    double u = (r0 * delta[0] + r1 * delta[1] + r2 * delta[2]) / g->length_sq[s];
    u = u < 0.0 ? 0.0 : (u > 1.0 ? 1.0 : u);
    const double g0 = r0 - u * delta[0], g1 = r1 - u * delta[1], g2 = r2 - u * delta[2];
    *t = u;
    return sqrt(g0 * g0 + g1 * g1 + g2 * g2);
}

/* Nearest segment to p (ties: the lowest index): its index, parameter and distance. */
static void nearest(const Grid *g, const double *p, Py_ssize_t *best_segment,
                    double *best_parameter, double *best_distance)
{
    Py_ssize_t c[3];
    double best = INFINITY, best_t = 0.0;
    Py_ssize_t best_s = -1;
    for (int a = 0; a < 3; a++)
        c[a] = a < g->dim ? cell_of(g, a, p[a]) : 0;
    for (Py_ssize_t r = 0;; r++) {
        /* The shell of cells at Chebyshev distance r from c, within the grid. */
        for (Py_ssize_t i = c[0] - r; i <= c[0] + r; i++) {
            if (i < 0 || i >= g->n[0])
                continue;
            for (Py_ssize_t j = c[1] - r; j <= c[1] + r; j++) {
                if (j < 0 || j >= g->n[1])
                    continue;
                const int rim = (i == c[0] - r || i == c[0] + r ||
                                 j == c[1] - r || j == c[1] + r);
                const Py_ssize_t step = (rim || r == 0) ? 1 : 2 * r;
                for (Py_ssize_t k = c[2] - r; k <= c[2] + r; k += step) {
                    if (k < 0 || k >= g->n[2])
                        continue;
                    const Py_ssize_t cell = (i * g->n[1] + j) * g->n[2] + k;
                    for (Py_ssize_t e = g->first[cell]; e < g->first[cell + 1]; e++) {
                        const Py_ssize_t s = g->index[e];
                        double t;
                        const double d = segment_distance(g, p, s, &t);
                        if (d < best || (d == best && s < best_s)) {
                            best = d;
                            best_s = s;
                            best_t = t;
                        }
                    }
                }
            }
        }
        /* Every segment not seen lies outside the (2r + 1)-cell block: at least as far as
         * the block's nearest inner face (a face on the grid's edge has nothing beyond). */
        double bound = INFINITY;
        for (int a = 0; a < g->dim; a++) {
            if (c[a] - r > 0)
                bound = fmin(bound, p[a] - (g->lo[a] + (double)(c[a] - r) * g->h));
            if (c[a] + r < g->n[a] - 1)
                bound = fmin(bound, g->lo[a] + (double)(c[a] + r + 1) * g->h - p[a]);
        }
        /* Less the rounding of the faces and of the cells the segments were binned in. */
        if (bound == INFINITY || best <= bound * (1.0 - 1e-12) - g->slack)
            break;
    }
    *best_segment = best_s;
    *best_parameter = best_t;
    *best_distance = best;
}

/* nearest_segments(points, start, delta, length_sq, end, segment, parameter, distance):
 * points (N, D), start and delta (S, D), length_sq (S,), end (S, 2) for D = 2 or None for
 * D = 3; writes each point's nearest segment (int64), parameter and distance (N,). */
static PyObject *nearest_segments(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *names[] = {"points", "start", "delta", "length_sq", "end", "segment",
                                  "parameter", "distance"};
    static const int ranks[] = {2, 2, 2, 1, 2, 1, 1, 1};
    Py_buffer views[8];
    int got = 0, have_end = 0;
    PyObject *result = NULL;
    Grid g = {0};
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "nearest_segments takes 8 arguments (points, start, "
                        "delta, length_sq, end, segment, parameter, distance)");
        return NULL;
    }
    for (; got < 8; got++) {
        int ok;
        if (got == 4 && args[4] == Py_None)
            continue;
        if (got == 5)
            ok = get_int64_buffer(args[5], &views[5], 1, 1, names[5]);
        else
            ok = get_float64_buffer(args[got], &views[got], ranks[got], got >= 6, names[got]);
        if (ok < 0)
            goto done;
        have_end |= got == 4;
    }
    {
        const Py_ssize_t n = views[0].shape[0], dim = views[0].shape[1];
        const Py_ssize_t count = views[1].shape[0];
        int shapes_ok = (dim == 2 || dim == 3) && count > 0 &&
                        views[1].shape[1] == dim && views[2].shape[0] == count &&
                        views[2].shape[1] == dim && views[3].shape[0] == count &&
                        views[5].shape[0] == n && views[6].shape[0] == n &&
                        views[7].shape[0] == n;
        if (dim == 2)
            shapes_ok = shapes_ok && have_end && views[4].shape[0] == count &&
                        views[4].shape[1] == 2;
        else
            shapes_ok = shapes_ok && !have_end;
        if (!shapes_ok) {
            PyErr_SetString(PyExc_ValueError,
                            "nearest_segments: points (N, D), start and delta (S, D), "
                            "length_sq (S,), end (S, 2) if D = 2 else None, outputs (N,); "
                            "D = 2 or 3, S > 0");
            goto done;
        }
        g.dim = (int)dim;
        g.count = count;
        g.start = views[1].buf;
        g.delta = views[2].buf;
        g.length_sq = views[3].buf;
        g.end = have_end ? views[4].buf : NULL;
        if (build_grid(&g) < 0)
            goto done;
        const double *points = views[0].buf;
        Py_ssize_t *segment = views[5].buf;
        double *parameter = views[6].buf, *distance = views[7].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < n; i++)
            nearest(&g, points + dim * i, segment + i, parameter + i, distance + i);
        Py_END_ALLOW_THREADS
        PyMem_Free(g.first);
        PyMem_Free(g.index);
    }
    result = Py_NewRef(Py_None);
done:
    for (int v = got - 1; v >= 0; v--)
        if (v != 4 || have_end)
            PyBuffer_Release(&views[v]);
    return result;
}

static PyMethodDef methods[] = {
    {"nearest_segments", (PyCFunction)(void (*)(void))nearest_segments, METH_FASTCALL,
     "Each point's nearest polyline segment, exact (path_error's search)."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_nearest_segment", "flexarm's compiled path-error search.", -1,
    methods
};

PyMODINIT_FUNC PyInit__nearest_segment(void)
{
    return PyModule_Create(&module);
}
