/* The reference plant's control period in C: ReferencePlant.step's Euler path (the wheel torques,
 * _euler_period, the finiteness check and _observe), operation for operation.
 *
 * Each line below is the Python code's expression with the same floating-point operations in the
 * same order (left to right, as Python evaluates them), built with -ffp-contract=off (no fused
 * multiply-add) and without sin/cos fused into sincos, and calling the same libm functions
 * (atan, cos, sin, sqrt) as Python's math module: the numbers are the Python loop's, bit for bit
 * (tests/plants/test_native_kernels.py runs both on real runs). Where Python would raise (cos
 * of an infinite angle) this raises the same exception.
 *
 * euler_period(state, tau, k, loads, mu, bias, xi, side, disturbance, acc, tyre_force,
 *              observation, h, n_sub, r, ks, w0, m, inertia, j_eq, c_eq, a_f,
 *              load_transfer, cg_height, half_l, half_b, static_load, gravity)
 *     -> (a_x, a_y, loads, finite)
 *
 * state (list of 14 floats) is advanced in place under the clipped motor torques tau (wheel
 * torque k tau); tyre_force (a C-contiguous float64 buffer of 8) receives the last step's
 * (F_x, F_y) per wheel; loads is the list the last step used (a new one with load transfer,
 * else the argument); when the new state is finite, observation (44 float64) receives the
 * observation's numbers in FLAT_LAYOUT's order (ssmr_mj.plants.observation).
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

static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t n, const char *name) {
    if (PyObject_GetBuffer(obj, view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    if (view->len != n * (Py_ssize_t)sizeof(double) || view->itemsize != sizeof(double)
        || view->format == NULL || strcmp(view->format, "d") != 0) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_TypeError, "euler_period: %s must be %zd C-contiguous float64", name, n);
        return -1;
    }
    return 0;
}

enum { N_ARGS = 28, FIRST_SCALAR = 12 };

static PyObject *euler_period(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != N_ARGS) {
        PyErr_Format(PyExc_TypeError, "euler_period: need %d arguments, got %zd", N_ARGS, nargs);
        return NULL;
    }
    PyObject *state = args[0];
    if (!PyList_CheckExact(state) || PyList_GET_SIZE(state) != 14) {
        PyErr_SetString(PyExc_TypeError, "euler_period: state must be a list of 14 floats");
        return NULL;
    }
    double st[14], tau[4], loads[4], mu[4], bias[4], xi[4], side[4], dist[3], acc[2], k;
    if (read_doubles(state, 14, st, "state") || read_doubles(args[1], 4, tau, "tau")
        || (k = PyFloat_AsDouble(args[2]), k == -1.0 && PyErr_Occurred())
        || read_doubles(args[3], 4, loads, "loads") || read_doubles(args[4], 4, mu, "mu")
        || read_doubles(args[5], 4, bias, "bias") || read_doubles(args[6], 4, xi, "xi")
        || read_doubles(args[7], 4, side, "side") || read_doubles(args[8], 3, dist, "disturbance")
        || read_doubles(args[9], 2, acc, "acc"))
        return NULL;
    /* args[12..27]: h, n_sub, r, ks, w0, m, inertia, j_eq, c_eq, a_f, load_transfer,
       cg_height, half_l, half_b, static_load, gravity */
    double v[16];
    for (int j = 0; j < 16; j++) {
        if (j == 1 || j == 10) continue;
        v[j] = PyFloat_AsDouble(args[FIRST_SCALAR + j]);
        if (v[j] == -1.0 && PyErr_Occurred()) return NULL;
    }
    const double h = v[0], r = v[2], ks = v[3], w0 = v[4], m = v[5], inertia = v[6];
    const double j_eq = v[7], c_eq = v[8], a_f = v[9];
    const double cg_height = v[11], half_l = v[12], half_b = v[13], n0 = v[14], gravity = v[15];
    long n_sub = PyLong_AsLong(args[FIRST_SCALAR + 1]);
    if (n_sub == -1 && PyErr_Occurred()) return NULL;
    int load_transfer = PyObject_IsTrue(args[FIRST_SCALAR + 10]);
    if (load_transfer < 0) return NULL;
    double wheel_torque[4];
    for (int i = 0; i < 4; i++) wheel_torque[i] = k * tau[i];

    Py_buffer forces, obs;
    if (get_buffer(args[10], &forces, 8, "tyre_force")) return NULL;
    if (get_buffer(args[11], &obs, 44, "observation")) {
        PyBuffer_Release(&forces);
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
                double load = n0 - CHI[i] * d_long + SIGMA[i] * d_lat;
                loads[i] = load > 0.0 ? load : 0.0; /* max(0.0, load): 0.0 unless load > 0 */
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
            PyBuffer_Release(&forces);
            PyBuffer_Release(&obs);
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
    double *tf = (double *)forces.buf;
    for (int i = 0; i < 4; i++) {
        tf[2 * i] = fx_last[i];
        tf[2 * i + 1] = fy_last[i];
    }
    PyBuffer_Release(&forces);
    st[0] = x;
    st[1] = y;
    st[2] = phi;
    st[3] = vx;
    st[4] = vy;
    st[5] = w;
    int finite = 1;
    for (int i = 0; i < 14; i++) finite &= isfinite(st[i]) != 0;
    if (finite) {
        /* ReferencePlant._observe: FLAT_LAYOUT's order (ssmr_mj.plants.observation) */
        double *o = (double *)obs.buf;
        for (int i = 0; i < 14; i++) o[i] = st[i];
        for (int i = 0; i < 8; i++) o[14 + i] = k * st[6 + i];
        for (int i = 22; i < 28; i++) o[i] = 0.0;
        o[28] = st[5];
        o[29] = a_x;
        o[30] = a_y;
        o[31] = gravity;
        double half = 0.5 * st[2];
        o[32] = cos(half);
        o[33] = 0.0;
        o[34] = 0.0;
        o[35] = sin(half);
        for (int i = 0; i < 4; i++) {
            o[36 + i] = loads[i];
            o[40 + i] = tau[i];
        }
    }
    PyBuffer_Release(&obs);
    PyObject *loads_out;
    if (load_transfer && n_sub > 0) {
        loads_out = PyList_New(4);
        if (loads_out == NULL || set_list(loads_out, 0, 4, loads)) {
            Py_XDECREF(loads_out);
            return NULL;
        }
    } else {
        loads_out = Py_NewRef(args[3]);
    }
    for (Py_ssize_t i = 0; i < 14; i++) {
        PyObject *item = PyFloat_FromDouble(st[i]);
        if (item == NULL || PyList_SetItem(state, i, item) < 0) { /* steals item */
            Py_DECREF(loads_out);
            return NULL;
        }
    }
    return Py_BuildValue("(ddNN)", a_x, a_y, loads_out, PyBool_FromLong(finite));
}

static PyMethodDef methods[] = {
    {"euler_period", (PyCFunction)(void (*)(void))euler_period, METH_FASTCALL,
     "One control period of the reference plant's semi-implicit Euler steps (see the source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_reference_native",
    "The reference plant's control period, compiled (ssmr_mj.plants.reference).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__reference_native(void) { return PyModule_Create(&module_def); }
