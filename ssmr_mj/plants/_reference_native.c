/* The reference plant's control period in C: ReferencePlant._euler_period, operation for operation.
 *
 * Each line below is the Python loop's expression with the same floating-point operations in the
 * same order (left to right, as Python evaluates them), built with -ffp-contract=off (no fused
 * multiply-add) and without sin/cos fused into sincos, and calling the same libm functions
 * (atan, cos, sin, sqrt) as Python's math module: the numbers are the Python loop's, bit for bit
 * (tests/plants/test_native_kernels.py runs both on real runs). Where Python would raise (cos
 * of an infinite angle, a division by zero) this raises the same exception.
 *
 * euler_period(state, wheel_torque, loads, mu, bias, xi, side, disturbance, acc, tyre_force,
 *              h, n_sub, r, ks, w0, m, inertia, j_eq, c_eq, a_f,
 *              load_transfer, cg_height, half_l, half_b, static_load)
 *     -> (a_x, a_y, loads)
 *
 * state (list of 14 floats) is advanced in place; tyre_force (a C-contiguous float64 buffer of
 * 8) receives the last step's (F_x, F_y) per wheel; loads is the list the last step used (a new
 * one with load transfer, else the argument).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

static const double TWO_OVER_PI = 2.0 / 3.141592653589793;
static const double SIGMA[4] = {-1.0, 1.0, -1.0, 1.0};
static const double CHI[4] = {1.0, 1.0, -1.0, -1.0};

static int read_doubles(PyObject *obj, Py_ssize_t n, double *out, const char *name) {
    PyObject *seq = PySequence_Fast(obj, name);
    if (seq == NULL) return -1;
    if (PySequence_Fast_GET_SIZE(seq) != n) {
        PyErr_Format(PyExc_ValueError, "%s: need %zd values", name, n);
        Py_DECREF(seq);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(seq);
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(seq);
            return -1;
        }
    }
    Py_DECREF(seq);
    return 0;
}

static int set_list(PyObject *list, Py_ssize_t start, Py_ssize_t n, const double *values) {
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *v = PyFloat_FromDouble(values[i]);
        if (v == NULL) return -1;
        PyList_SET_ITEM(list, start + i, v);  /* steals v */
    }
    return 0;
}

/* Python's math.cos/math.sin raise ValueError("math domain error") for an infinite argument. */
static int check_angle(double phi) {
    if (isinf(phi)) {
        PyErr_SetString(PyExc_ValueError, "math domain error");
        return -1;
    }
    return 0;
}

static PyObject *euler_period(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 25) {
        PyErr_Format(PyExc_TypeError, "euler_period: need 25 arguments, got %zd", nargs);
        return NULL;
    }
    PyObject *state = args[0];
    if (!PyList_CheckExact(state) || PyList_GET_SIZE(state) != 14) {
        PyErr_SetString(PyExc_TypeError, "euler_period: state must be a list of 14 floats");
        return NULL;
    }
    double st[14], wheel_torque[4], loads[4], mu[4], bias[4], xi[4], side[4], dist[3], acc[2];
    if (read_doubles(state, 14, st, "state") || read_doubles(args[1], 4, wheel_torque, "wheel_torque")
        || read_doubles(args[2], 4, loads, "loads") || read_doubles(args[3], 4, mu, "mu")
        || read_doubles(args[4], 4, bias, "bias") || read_doubles(args[5], 4, xi, "xi")
        || read_doubles(args[6], 4, side, "side") || read_doubles(args[7], 3, dist, "disturbance")
        || read_doubles(args[8], 2, acc, "acc"))
        return NULL;
    /* args[10..24]: h, n_sub, r, ks, w0, m, inertia, j_eq, c_eq, a_f, load_transfer,
       cg_height, half_l, half_b, static_load */
    double v[15];
    for (int k = 0; k < 15; k++) {
        if (k == 1 || k == 10) continue;
        v[k] = PyFloat_AsDouble(args[10 + k]);
        if (v[k] == -1.0 && PyErr_Occurred()) return NULL;
    }
    const double h = v[0], r = v[2], ks = v[3], w0 = v[4], m = v[5], inertia = v[6];
    const double j_eq = v[7], c_eq = v[8], a_f = v[9];
    const double cg_height = v[11], half_l = v[12], half_b = v[13], n0 = v[14];
    long n_sub = PyLong_AsLong(args[11]);
    if (n_sub == -1 && PyErr_Occurred()) return NULL;
    int load_transfer = PyObject_IsTrue(args[20]);
    if (load_transfer < 0) return NULL;

    Py_buffer view;
    if (PyObject_GetBuffer(args[9], &view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return NULL;
    if (view.len != 8 * (Py_ssize_t)sizeof(double) || view.itemsize != sizeof(double)
        || view.format == NULL || strcmp(view.format, "d") != 0) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_TypeError, "euler_period: tyre_force must be 8 C-contiguous float64");
        return NULL;
    }

    double x = st[0], y = st[1], phi = st[2], vx = st[3], vy = st[4], w = st[5];
    double *th = st + 6, *thd = st + 10;
    double a_x = acc[0], a_y = acc[1];
    const double dx = dist[0], dy = dist[1], dphi = dist[2];
    double fx_last[4] = {0.0, 0.0, 0.0, 0.0}, fy_last[4] = {0.0, 0.0, 0.0, 0.0};
    double thdd[4];
    for (long step = 0; step < n_sub; step++) {
        if (load_transfer) {
            /* ReferencePlant._update_loads from the last step's acceleration */
            double d_long = m * a_x * cg_height / (4.0 * half_l);
            double d_lat = m * a_y * cg_height / (4.0 * half_b);
            for (int i = 0; i < 4; i++) {
                double v = n0 - CHI[i] * d_long + SIGMA[i] * d_lat;
                loads[i] = v > 0.0 ? v : 0.0; /* max(0.0, v): 0.0 unless v > 0 */
            }
        }
        double sum_fx = 0.0, sum_fy = 0.0, moment = 0.0;
        for (int i = 0; i < 4; i++) {
            double sx = r * thd[i] - vx - side[i] * w;
            double sy = -(vy + xi[i] * w);
            double a = sqrt(sx * sx + sy * sy);
            double g = mu[i] * loads[i] * TWO_OVER_PI * (a > 1e-12 ? atan(ks * a) / a : ks);
            double fx = g * sx, fy = g * sy;
            fx_last[i] = fx;
            fy_last[i] = fy;
            sum_fx += fx;
            sum_fy += fy;
            moment += side[i] * fx + xi[i] * fy;
            double drag = c_eq * thd[i] + a_f * atan(thd[i] / w0);
            thdd[i] = (wheel_torque[i] - r * fx - drag - bias[i]) / j_eq;
        }
        a_x = (sum_fx + dx) / m;
        a_y = (sum_fy + dy) / m;
        double vx_new = vx + h * (a_x + w * vy);
        double vy_new = vy + h * (a_y - w * vx);
        double w_new = w + h * ((moment + dphi) / inertia);
        vx = vx_new;
        vy = vy_new;
        w = w_new;
        if (check_angle(phi)) {
            PyBuffer_Release(&view);
            return NULL;
        }
        double c = cos(phi), s = sin(phi);
        x += h * (vx * c - vy * s);
        y += h * (vx * s + vy * c);
        phi = phi + h * w;
        for (int i = 0; i < 4; i++) {
            thd[i] += h * thdd[i];
            th[i] += h * thd[i];
        }
    }
    double *tf = (double *)view.buf;
    for (int i = 0; i < 4; i++) {
        tf[2 * i] = fx_last[i];
        tf[2 * i + 1] = fy_last[i];
    }
    PyBuffer_Release(&view);
    st[0] = x;
    st[1] = y;
    st[2] = phi;
    st[3] = vx;
    st[4] = vy;
    st[5] = w;
    PyObject *loads_out;
    if (load_transfer && n_sub > 0) {
        loads_out = PyList_New(4);
        if (loads_out == NULL || set_list(loads_out, 0, 4, loads)) {
            Py_XDECREF(loads_out);
            return NULL;
        }
    } else {
        loads_out = Py_NewRef(args[2]);
    }
    /* the items are replaced one by one: PyList_SET_ITEM needs the old references released */
    for (Py_ssize_t i = 0; i < 14; i++) {
        PyObject *v = PyFloat_FromDouble(st[i]);
        if (v == NULL) {
            Py_DECREF(loads_out);
            return NULL;
        }
        if (PyList_SetItem(state, i, v) < 0) { /* steals v, releases the old item */
            Py_DECREF(loads_out);
            return NULL;
        }
    }
    return Py_BuildValue("(ddN)", a_x, a_y, loads_out);
}

static PyMethodDef methods[] = {
    {"euler_period", (PyCFunction)(void (*)(void))euler_period, METH_FASTCALL,
     "One control period of the reference plant's semi-implicit Euler steps (see the source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_reference_native",
    "The reference plant's control period, compiled (ssmr_mj.plants.reference).", -1, methods,
};

PyMODINIT_FUNC PyInit__reference_native(void) { return PyModule_Create(&module_def); }
