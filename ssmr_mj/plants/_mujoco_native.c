/* The MuJoCo plant's control period in C: Simulation.step's clip, its n_sub calls of mj_step with
 * the load sums, _check's fast test and observe (ssmr_mj/plants/mujoco.py), operation for
 * operation.
 *
 * No MuJoCo header and no link step: bind() gets the addresses of mj_step and of the two log
 * handler functions from the libmujoco that `import mujoco` loaded (ctypes, mujoco.py), and
 * period() gets the addresses of the model, the data and the arrays it reads (numpy views of that
 * MjData's memory, which the Simulation keeps for its life). mj_step is the bindings' own call
 * with the GIL released, as `mujoco.mj_step` releases it; an mjERROR inside it is caught as the
 * bindings catch it (python/mujoco/errors.h: a thread-local log handler that longjmps back here)
 * and raised as mujoco.FatalError with the same message, and warnings go on to the handler that
 * was active (the project's Python one, set with mujoco.set_mju_user_warning).
 *
 * The sums and products are the Python code's, left to right, built with -ffp-contract=off and
 * libm's atan2, cos and sin (math.atan2's special cases written out): the numbers are the Python
 * loop's, bit for bit (tests/plants/test_native_kernels.py).
 *
 * period(layout, command, limit, buf, mean_load, yaw_state, warning_total, length, gain) -> int
 *   0: done, buf (44 float64) holds the observation's numbers in FLAT_LAYOUT's order;
 *   1: nothing done (the command is not n_u finite numbers): the Python code takes it;
 *   2: stepped and mean_load set, but a warning was counted or the state is non-finite or
 *      fell off: the Python code's _check and observe take it from there.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* mjLogMessage and mjfLogHandler of MuJoCo 4.0.1 (include/mujoco/mjtype.h). */
typedef struct {
    int level;
    int topic;
    char subject[1024];
    const char *body;
    const char *func;
    const char *file;
    int line;
    int timestamp;
} LogMessage;
typedef void (*LogHandler)(const LogMessage *);
enum { LOG_ERROR = 3 }; /* mjLOG_ERROR */

typedef void (*StepFn)(const void *, void *);
typedef LogHandler (*SetTlsFn)(LogHandler);
typedef LogHandler (*GetGlobalFn)(void);

static StepFn mj_step;
static SetTlsFn set_tls_handler;
static GetGlobalFn get_global_handler;
static PyObject *fatal_error; /* mujoco.FatalError */

static _Thread_local jmp_buf error_jump;
static _Thread_local char error_text[2048];
static _Thread_local LogHandler forward;

static void on_message(const LogMessage *msg) {
    if (msg->level != LOG_ERROR) {
        if (forward != NULL) forward(msg);
        return;
    }
    if (msg->func != NULL)
        snprintf(error_text, sizeof error_text, "%s: %s", msg->func, msg->subject);
    else
        snprintf(error_text, sizeof error_text, "%s", msg->subject);
    longjmp(error_jump, 1);
}

/* n calls of mj_step, the loads summed after each from 0.0 in step order; 0, or 1 on an mjERROR
 * (error_text holds it). Runs without the GIL. */
static int run_steps(const void *m, void *d, long n, const double *loads, double *sum) {
    LogHandler previous = set_tls_handler(on_message);
    LogHandler saved_forward = forward;
    forward = previous != NULL ? previous : get_global_handler();
    if (setjmp(error_jump) != 0) {
        forward = saved_forward;
        set_tls_handler(previous);
        return 1;
    }
    double t0 = 0.0, t1 = 0.0, t2 = 0.0, t3 = 0.0;
    for (long i = 0; i < n; i++) {
        mj_step(m, d);
        t0 += loads[0];
        t1 += loads[1];
        t2 += loads[2];
        t3 += loads[3];
    }
    forward = saved_forward;
    set_tls_handler(previous);
    sum[0] = t0;
    sum[1] = t1;
    sum[2] = t2;
    sum[3] = t3;
    return 0;
}

static PyObject *bind(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "bind(mj_step, set_tls, get_global, FatalError)");
        return NULL;
    }
    void *p[3];
    for (int i = 0; i < 3; i++) {
        p[i] = PyLong_AsVoidPtr(args[i]);
        if (p[i] == NULL) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "bind: null address");
            return NULL;
        }
    }
    mj_step = (StepFn)p[0];
    set_tls_handler = (SetTlsFn)p[1];
    get_global_handler = (GetGlobalFn)p[2];
    Py_INCREF(args[3]);
    Py_XSETREF(fatal_error, args[3]);
    Py_RETURN_NONE;
}

/* layout: int64 array of the addresses and indices period() reads (see L_* below). */
enum {
    L_MODEL, L_DATA, L_NSUB, L_SENSORDATA, L_LOADS, L_QPOS, L_NQ, L_QVEL, L_NV, L_XMAT1,
    L_CTRL, L_NU, L_WARNINGS, L_WARNING_STRIDE, L_NWARNING, L_ROOT_Q, L_ROOT_V, L_OBSERVED,
    N_OBSERVED = 30, L_SIZE = L_OBSERVED + N_OBSERVED
};
enum { FLAT_SIZE = 44, DAMPER = 22, LOAD = 36, TORQUE = 40 };
static const double PI = 3.141592653589793; /* math.pi */

static int get_doubles(PyObject *obj, Py_buffer *view, Py_ssize_t n, const char *name) {
    if (PyObject_GetBuffer(obj, view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    if (view->len != n * (Py_ssize_t)sizeof(double) || view->format == NULL
        || strcmp(view->format, "d") != 0) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_TypeError, "period: %s must be %zd C-contiguous float64", name, n);
        return -1;
    }
    return 0;
}

/* math.atan2: CPython's special cases, then libm's atan2 (only finite arguments reach here,
 * so the zero case is the one that applies). */
static double py_atan2(double y, double x) {
    if (y == 0.0) return copysign(1.0, x) == 1.0 ? copysign(0.0, y) : copysign(PI, y);
    return atan2(y, x);
}

static PyObject *period(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 9) {
        PyErr_Format(PyExc_TypeError, "period: need 9 arguments, got %zd", nargs);
        return NULL;
    }
    if (mj_step == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "period: bind() was not called");
        return NULL;
    }
    Py_buffer lv;
    if (PyObject_GetBuffer(args[0], &lv, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
    if (lv.len != L_SIZE * 8 || lv.itemsize != 8
        || (strcmp(lv.format, "q") != 0 && strcmp(lv.format, "l") != 0)) {
        PyBuffer_Release(&lv);
        PyErr_Format(PyExc_TypeError, "period: layout must be %d int64", L_SIZE);
        return NULL;
    }
    int64_t L[L_SIZE];
    memcpy(L, lv.buf, sizeof L);
    PyBuffer_Release(&lv);

    /* Simulation.step's command: n_u finite numbers, clipped to +-limit (min(max(x, -lim), lim)) */
    PyObject *command = args[1];
    if (!PyList_CheckExact(command) || PyList_GET_SIZE(command) != L[L_NU])
        return PyLong_FromLong(1);
    double limit = PyFloat_AsDouble(args[2]);
    if (limit == -1.0 && PyErr_Occurred()) return NULL;
    double ctrl[8];
    if (L[L_NU] > 8) return PyLong_FromLong(1);
    for (Py_ssize_t i = 0; i < L[L_NU]; i++) {
        double x = PyFloat_AsDouble(PyList_GET_ITEM(command, i));
        if (x == -1.0 && PyErr_Occurred()) return NULL;
        if (!isfinite(x)) return PyLong_FromLong(1);
        x = -limit > x ? -limit : x;
        ctrl[i] = limit < x ? limit : x;
    }
    long long warning_total = PyLong_AsLongLong(args[6]);
    if (warning_total == -1 && PyErr_Occurred()) return NULL;
    double length = PyFloat_AsDouble(args[7]);
    if (length == -1.0 && PyErr_Occurred()) return NULL;
    double gain = PyFloat_AsDouble(args[8]);
    if (gain == -1.0 && PyErr_Occurred()) return NULL;
    Py_buffer bv, mv, yv;
    if (get_doubles(args[3], &bv, FLAT_SIZE, "buf") < 0) return NULL;
    if (get_doubles(args[4], &mv, 4, "mean_load") < 0) {
        PyBuffer_Release(&bv);
        return NULL;
    }
    if (get_doubles(args[5], &yv, 2, "yaw_state") < 0) {
        PyBuffer_Release(&bv);
        PyBuffer_Release(&mv);
        return NULL;
    }
    double *buf = bv.buf, *mean = mv.buf, *yaw_state = yv.buf;

    const double *sensordata = (const double *)(intptr_t)L[L_SENSORDATA];
    const double *qpos = (const double *)(intptr_t)L[L_QPOS];
    const double *qvel = (const double *)(intptr_t)L[L_QVEL];
    double *d_ctrl = (double *)(intptr_t)L[L_CTRL];
    for (Py_ssize_t i = 0; i < L[L_NU]; i++) d_ctrl[i] = ctrl[i];

    double sum[4];
    int failed;
    Py_BEGIN_ALLOW_THREADS
    failed = run_steps((const void *)(intptr_t)L[L_MODEL], (void *)(intptr_t)L[L_DATA],
                       (long)L[L_NSUB], sensordata + L[L_LOADS], sum);
    Py_END_ALLOW_THREADS
    int status = 0;
    if (failed) {
        /* a Python warning handler that raised left its exception (the bindings do the same) */
        if (!PyErr_Occurred()) PyErr_SetString(fatal_error, error_text);
        goto done;
    }
    double n = (double)L[L_NSUB];
    for (int i = 0; i < 4; i++) mean[i] = sum[i] / n;

    /* _check's fast test: a new warning of any kind, a non-finite state, the fell-off height */
    const char *warnings = (const char *)(intptr_t)L[L_WARNINGS];
    long long total = 0;
    for (int64_t i = 0; i < L[L_NWARNING]; i++)
        total += *(const int *)(warnings + i * L[L_WARNING_STRIDE]);
    int finite = 1;
    for (int64_t i = 0; i < L[L_NQ]; i++) finite &= isfinite(qpos[i]) != 0;
    for (int64_t i = 0; i < L[L_NV]; i++) finite &= isfinite(qvel[i]) != 0;
    const double *root = qpos + L[L_ROOT_Q];
    if (total != warning_total || !finite || root[2] < -2.0 /* FELL_OFF_Z_M */) {
        status = 2;
        goto done;
    }

    /* observe, with yaw_rad's unwrap (yaw_state: the last yaw and the turns) */
    double w = root[3], x = root[4], y = root[5], z = root[6];
    double yaw = py_atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    double step = yaw - yaw_state[0];
    if (step > PI)
        yaw_state[1] -= 2.0 * PI;
    else if (step < -PI)
        yaw_state[1] += 2.0 * PI;
    yaw_state[0] = yaw;
    yaw = yaw + yaw_state[1];
    double c = cos(yaw), s = sin(yaw);
    const double *v = qvel + L[L_ROOT_V];
    const double *xmat = (const double *)(intptr_t)L[L_XMAT1];
    buf[0] = root[0];
    buf[1] = root[1];
    buf[2] = yaw;
    buf[3] = c * v[0] + s * v[1];
    buf[4] = -s * v[0] + c * v[1];
    buf[5] = xmat[6] * v[3] + xmat[7] * v[4] + xmat[8] * v[5];
    for (int i = 0; i < N_OBSERVED; i++) buf[6 + i] = sensordata[L[L_OBSERVED + i]];
    for (int i = DAMPER; i < DAMPER + 4; i++) buf[i] = (length - buf[i]) * gain;
    for (int i = 0; i < 4; i++) buf[LOAD + i] = mean[i];
    for (int i = 0; i < 4; i++) buf[TORQUE + i] = d_ctrl[i];

done:
    PyBuffer_Release(&bv);
    PyBuffer_Release(&mv);
    PyBuffer_Release(&yv);
    if (PyErr_Occurred()) return NULL;
    return PyLong_FromLong(status);
}

static PyMethodDef methods[] = {
    {"bind", (PyCFunction)(void (*)(void))bind, METH_FASTCALL,
     "bind(mj_step, set_tls_log_handler, get_global_log_handler, FatalError): the addresses."},
    {"period", (PyCFunction)(void (*)(void))period, METH_FASTCALL,
     "period(layout, command, limit, buf, mean_load, yaw_state, warning_total, length, gain)"
     " -> 0 done, 1 not taken, 2 stepped: check in Python."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_mujoco_native",
    "The MuJoCo plant's control period in C (ssmr_mj/plants/mujoco.py).", -1, methods,
};

PyMODINIT_FUNC PyInit__mujoco_native(void) { return PyModule_Create(&module_def); }
