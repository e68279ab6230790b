/*
 * The plants' inner loops in C: the compiled backend of flexarm_plants/kernels.py.
 *
 * Each function is the Python function of the same name in kernels.py, statement for
 * statement: the same IEEE double operations in the same order, libm's sin/cos/exp/tanh/
 * sqrt (what Python's math module calls), built with -ffp-contract=off (no fused
 * multiply-add), so on one machine both backends give the same bits. kernels.py documents
 * the arguments; the tests compare the two backends (test/test_plant_kernels.py).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#include "_float64_buffer.h"

/* Read n doubles from a sequence of floats (the constants vector). */
static int read_constants(PyObject *seq, double *out, Py_ssize_t n)
{
    PyObject *fast = PySequence_Fast(seq, "constants must be a sequence of floats");
    if (fast == NULL)
        return -1;
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        PyErr_Format(PyExc_ValueError, "expected %zd constants, got %zd", n,
                     PySequence_Fast_GET_SIZE(fast));
        Py_DECREF(fast);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

static int read_doubles(PyObject *const *args, double *out, Py_ssize_t n)
{
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(args[i]);
        if (out[i] == -1.0 && PyErr_Occurred())
            return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------ flywheel rig */
/* The RK4 substeps of one sample (kernels.flywheel_substeps); x = {q1, q2, v1, v2}. */
static void flywheel_rk4(double *x, const double u1, const double u2, const double *c)
{
    double q1 = x[0], q2 = x[1], v1 = x[2], v2 = x[3];
    const double h = c[0];
    const long substeps = (long)c[1];
    const int spring = c[2] != 0.0, friction = c[3] != 0.0;
    const double r = c[4], d = c[5], l0 = c[6], mk = c[7];
    const double ia1 = c[8], ia2 = c[9], tc1 = c[10], tc2 = c[11], sc1 = c[12], sc2 = c[13];
    const double ivs1 = c[14], ivs2 = c[15], b1 = c[16], b2 = c[17], iveps = c[18];
    const double half = 0.5 * h, h6 = h / 6.0;
    const double dr = d * r, mdr = -d * r, rr = r * r;
    double qs1[4], qs2[4], vs1[4], vs2[4], acc1[4], acc2[4];
    for (long step = 0; step < substeps; step++) {
        qs1[0] = q1; qs2[0] = q2; vs1[0] = v1; vs2[0] = v2;
        for (int s = 0; s < 4; s++) {
            const double x1 = qs1[s], x2 = qs2[s], w1 = vs1[s], w2 = vs2[s];
            double a1 = u1, a2 = u2;
            if (spring) {
                const double s1 = sin(x1), c1 = cos(x1), s2 = sin(x2), c2 = cos(x2);
                const double dx = d + r * (c2 - c1);
                const double dy = r * (s2 - s1);
                const double length = sqrt(dx * dx + dy * dy);
                const double scale = mk * (length - l0) / length;
                const double s12 = sin(x1 - x2);
                a1 += scale * (dr * s1 + rr * s12);
                a2 += scale * (mdr * s2 - rr * s12);
            }
            if (friction) {
                double x = w1 * ivs1;
                a1 -= (tc1 + sc1 * exp(-x * x)) * tanh(w1 * iveps) + b1 * w1;
                x = w2 * ivs2;
                a2 -= (tc2 + sc2 * exp(-x * x)) * tanh(w2 * iveps) + b2 * w2;
            }
            acc1[s] = a1 * ia1;
            acc2[s] = a2 * ia2;
            if (s < 3) {
                const double k = s < 2 ? half : h;  /* stages 2 and 3 at h/2, stage 4 at h */
                qs1[s + 1] = q1 + k * w1;
                qs2[s + 1] = q2 + k * w2;
                vs1[s + 1] = v1 + k * acc1[s];
                vs2[s + 1] = v2 + k * acc2[s];
            }
        }
        q1 += h6 * (vs1[0] + 2.0 * vs1[1] + 2.0 * vs1[2] + vs1[3]);
        q2 += h6 * (vs2[0] + 2.0 * vs2[1] + 2.0 * vs2[2] + vs2[3]);
        v1 += h6 * (acc1[0] + 2.0 * acc1[1] + 2.0 * acc1[2] + acc1[3]);
        v2 += h6 * (acc2[0] + 2.0 * acc2[1] + 2.0 * acc2[2] + acc2[3]);
    }
    x[0] = q1; x[1] = q2; x[2] = v1; x[3] = v2;
}

static PyObject *flywheel_substeps(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double a[6], c[19];
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "flywheel_substeps takes 7 arguments");
        return NULL;
    }
    if (read_doubles(args, a, 6) < 0 || read_constants(args[6], c, 19) < 0)
        return NULL;
    flywheel_rk4(a, a[4], a[5], c);
    return Py_BuildValue("(dddd)", a[0], a[1], a[2], a[3]);
}

/* kernels.drive_limit: the same comparisons, so the same choices on ties. */
static double drive_limit(double u, const double velocity, const double limit,
                          const double no_load_speed)
{
    if (-limit > u)
        u = -limit;
    if (limit < u)
        u = limit;
    if (u * velocity > 0.0) {
        const double room = 1.0 - fabs(velocity) / no_load_speed;
        const double available = limit * (room > 0.0 ? room : 0.0);
        const double magnitude = fabs(u);
        u = copysign(available < magnitude ? available : magnitude, u);
    }
    return u;
}

/* kernels.flywheel_sample. The encoder reading's rint rounds half to even in the default
   rounding mode, keeps the sign of zero and passes infinities and NaN through, as
   kernels.round_half_even does. */
static PyObject *flywheel_sample(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double a[8], c[25];
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "flywheel_sample takes 9 arguments");
        return NULL;
    }
    if (read_doubles(args, a, 8) < 0 || read_constants(args[8], c, 25) < 0)
        return NULL;
    const double u1 = drive_limit(a[6], a[2], c[19], c[21]);
    const double u2 = drive_limit(a[7], a[3], c[20], c[22]);
    const double e1 = a[4], e2 = a[5], g = c[23], step = c[24];
    flywheel_rk4(a, u1, u2, c);
    return Py_BuildValue("(dddddddddd)", a[0], a[1], a[2], a[3], u1, u2, e1 + g * (u1 - e1),
                         e2 + g * (u2 - e2), rint(a[0] / step) * step,
                         rint(a[1] / step) * step);
}

/* ---------------------------------------------------------------- flexible arm */
typedef struct { double qm, wm, qt, wt; } ArmState;

static ArmState arm_rk4(double qm, double wm, double qt, double wt, double drive, double h,
                        double w0sq, double inv_j, double v, double cn)
{
    const double half = 0.5 * h;
    double d = qm - qt;
    const double am1 = (drive - v * wm - cn * d) * inv_j, at1 = w0sq * d;
    const double qm2 = qm + half * wm, wm2 = wm + half * am1;
    const double qt2 = qt + half * wt, wt2 = wt + half * at1;
    d = qm2 - qt2;
    const double am2 = (drive - v * wm2 - cn * d) * inv_j, at2 = w0sq * d;
    const double qm3 = qm + half * wm2, wm3 = wm + half * am2;
    const double qt3 = qt + half * wt2, wt3 = wt + half * at2;
    d = qm3 - qt3;
    const double am3 = (drive - v * wm3 - cn * d) * inv_j, at3 = w0sq * d;
    const double qm4 = qm + h * wm3, wm4 = wm + h * am3, qt4 = qt + h * wt3, wt4 = wt + h * at3;
    d = qm4 - qt4;
    const double am4 = (drive - v * wm4 - cn * d) * inv_j, at4 = w0sq * d;
    const double sixth = h / 6.0;
    ArmState out = {qm + sixth * (wm + 2.0 * wm2 + 2.0 * wm3 + wm4),
                    wm + sixth * (am1 + 2.0 * am2 + 2.0 * am3 + am4),
                    qt + sixth * (wt + 2.0 * wt2 + 2.0 * wt3 + wt4),
                    wt + sixth * (at1 + 2.0 * at2 + 2.0 * at3 + at4)};
    return out;
}

static void arm_rk4_link(double qm, double *qt, double *wt, double h, double w0sq)
{
    const double half = 0.5 * h;
    const double a1 = w0sq * (qm - *qt);
    const double qt2 = *qt + half * *wt, wt2 = *wt + half * a1;
    const double a2 = w0sq * (qm - qt2);
    const double qt3 = *qt + half * wt2, wt3 = *wt + half * a2;
    const double a3 = w0sq * (qm - qt3);
    const double qt4 = *qt + h * wt3, wt4 = *wt + h * a3;
    const double a4 = w0sq * (qm - qt4);
    const double sixth = h / 6.0;
    const double new_qt = *qt + sixth * (*wt + 2.0 * wt2 + 2.0 * wt3 + wt4);
    const double new_wt = *wt + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    *qt = new_qt;
    *wt = new_wt;
}

static PyObject *arm_substeps(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double a[4], c[7], held[2];
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "arm_substeps takes 8 arguments");
        return NULL;
    }
    if (read_doubles(args, a, 4) < 0 || read_doubles(args + 5, held, 2) < 0 ||
            read_constants(args[7], c, 7) < 0)
        return NULL;
    int stuck = PyObject_IsTrue(args[4]);
    if (stuck < 0)
        return NULL;
    double direction = held[0];
    const double drive = held[1];
    double qm = a[0], wm = a[1], qt = a[2], wt = a[3];
    const double h_sub = c[0];
    const long substeps = (long)c[1];
    const double w0sq = c[2], inv_j = c[3], v = c[4], cn = c[5], mu = c[6];
    for (long step = 0; step < substeps; step++) {
        if (mu == 0.0) {
            ArmState s = arm_rk4(qm, wm, qt, wt, drive, h_sub, w0sq, inv_j, v, cn);
            qm = s.qm; wm = s.wm; qt = s.qt; wt = s.wt;
            continue;
        }
        double h = h_sub;
        int depth = 0;
        for (;;) {
            if (stuck) {
                const double net = drive - cn * (qm - qt);
                if (fabs(net) <= mu) {
                    arm_rk4_link(qm, &qt, &wt, h, w0sq);
                    break;
                }
                stuck = 0;  /* break away in the direction of the net torque */
                direction = net > 0.0 ? 1.0 : -1.0;
            }
            ArmState s = arm_rk4(qm, wm, qt, wt, drive - mu * direction, h, w0sq, inv_j, v,
                                 cn);
            if (s.wm * direction >= 0.0) {
                if (s.wm != 0.0)
                    direction = s.wm > 0.0 ? 1.0 : -1.0;
                qm = s.qm; wm = s.wm; qt = s.qt; wt = s.wt;
                break;
            }
            /* The velocity reverses within the substep: integrate to zero velocity. */
            double fraction = wm / (wm - s.wm);
            fraction = 0.0 > fraction ? 0.0 : fraction;  /* Python's max(x, 0.0) */
            fraction = 1.0 < fraction ? 1.0 : fraction;  /* Python's min(x, 1.0) */
            ArmState part = arm_rk4(qm, wm, qt, wt, drive - mu * direction, fraction * h,
                                    w0sq, inv_j, v, cn);
            qm = part.qm; qt = part.qt; wt = part.wt;
            wm = 0.0;
            const double net = drive - cn * (qm - qt);
            if (fabs(net) <= mu)
                stuck = 1;
            else
                direction = net > 0.0 ? 1.0 : -1.0;
            const double rest = (1.0 - fraction) * h;
            if (!(rest > 0.0 && depth < 2))
                break;
            h = rest;
            depth += 1;
        }
    }
    return Py_BuildValue("(ddddNd)", qm, wm, qt, wt, PyBool_FromLong(stuck), direction);
}

/* -------------------------------------------------------------------- cmm axes */
static PyObject *linear_zoh_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *names[] = {"ad", "bd", "ed", "x", "", "", "outputs", "next_state",
                                  "next_outputs"};
    static const int dims[] = {2, 2, 1, 1, 0, 0, 2, 1, 1};
    Py_buffer views[9];
    int got = 0;
    PyObject *result = NULL;
    double u[2];
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "linear_zoh_step takes 9 arguments");
        return NULL;
    }
    if (read_doubles(args + 4, u, 2) < 0)
        return NULL;
    const double u1 = u[0], u2 = u[1];
    for (int i = 0; i < 9; i++) {
        if (dims[i] == 0)
            continue;
        if (get_float64_buffer(args[i], &views[i], dims[i], i >= 7, names[i]) < 0)
            goto done;
        got |= 1 << i;
    }
    {
        const Py_ssize_t n = views[3].shape[0], m = views[6].shape[0];
        if (views[0].shape[0] != n || views[0].shape[1] != n || views[1].shape[0] != n ||
                views[1].shape[1] != 2 || views[2].shape[0] != n || views[6].shape[1] != n ||
                views[7].shape[0] != n || views[8].shape[0] != m) {
            PyErr_SetString(PyExc_ValueError, "linear_zoh_step: inconsistent shapes");
            goto done;
        }
        const double *ad = views[0].buf, *bd = views[1].buf, *ed = views[2].buf;
        const double *x = views[3].buf, *out = views[6].buf;
        double *nxt = views[7].buf, *y = views[8].buf;
        for (Py_ssize_t i = 0; i < n; i++) {
            double acc = 0.0;
            for (Py_ssize_t j = 0; j < n; j++)
                acc += ad[i * n + j] * x[j];
            nxt[i] = acc + (bd[2 * i] * u1 + bd[2 * i + 1] * u2) + ed[i];
        }
        for (Py_ssize_t i = 0; i < m; i++) {
            double acc = 0.0;
            for (Py_ssize_t j = 0; j < n; j++)
                acc += out[i * n + j] * nxt[j];
            y[i] = acc;
        }
    }
    result = Py_NewRef(Py_None);
done:
    for (int i = 0; i < 9; i++)
        if (got & (1 << i))
            PyBuffer_Release(&views[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"flywheel_substeps", (PyCFunction)(void (*)(void))flywheel_substeps, METH_FASTCALL,
     "The flywheel rig's RK4 substeps of one sample (kernels.flywheel_substeps)."},
    {"flywheel_sample", (PyCFunction)(void (*)(void))flywheel_sample, METH_FASTCALL,
     "The flywheel rig's whole sample (kernels.flywheel_sample)."},
    {"arm_substeps", (PyCFunction)(void (*)(void))arm_substeps, METH_FASTCALL,
     "The flexible arm's substeps of one sample (kernels.arm_substeps)."},
    {"linear_zoh_step", (PyCFunction)(void (*)(void))linear_zoh_step, METH_FASTCALL,
     "One exact ZOH step of a linear plant, in place (kernels.linear_zoh_step)."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels", "flexarm's compiled plant kernels.", -1, methods
};

PyMODINIT_FUNC PyInit__kernels(void)
{
    return PyModule_Create(&module);
}
