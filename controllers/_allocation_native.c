/* The control allocation in C: ControlAllocation.allocate with _solve_q, _wheel_forces, _yaw and
 * tyre.inverse_slip, operation for operation.
 *
 * Each expression is the Python one with the same floating-point operations in the same order
 * (left to right, as Python evaluates them), built with -ffp-contract=off (no fused
 * multiply-add), calling the same libm functions (atan, tan, sqrt) as Python's math module, and
 * with Python's min/max/abs/copysign semantics (NaN included): the numbers are the Python
 * code's, bit for bit (tests/plants/test_native_kernels.py runs both). Where Python would raise
 * (|f| >= 1 in inverse_slip, a division by zero) this raises the same exception.
 *
 * inverse_slip(f, s_y, k_s, guess, tol_mps, max_iter) -> (s_x, F_y / (f_k N), dF_y/dF_x)
 * filter_loads(vals, estimate, static, gain, floor) -> (estimate, loads) or None
 *     ControlAllocation.loads after the conversion of the reading to floats: None if the 4
 *     values are not all finite and >= 0; else the estimate list (updated in place, or a new
 *     one started at static if estimate is None) and the floored loads.
 * allocate(u_x, u_phi, v_y, omega, loads_n, weights, available, force, slip, lateral, dfy,
 *          dfdq, lateral_moment, mu, friction_clip, torque_bound, half_b, half_l, k_s,
 *          slip_tol, slip_max_iter, compensate, yaw_tol, saturation_tol, max_iter)
 *     -> (bound, q, force_clipped, yaw_residual, yaw_saturated, wheel_saturated,
 *         lateral_moment, iterations)
 *     force, slip, lateral, dfy, dfdq (lists of 4) are updated in place as the Python methods
 *     update ControlAllocation's lists (slip is also the warm start); slip_tol and yaw_tol
 *     are the solves' tolerances (the precise_* ones while ControlAllocation.precise is set),
 *     saturation_tol the yaw_tolerance_nm of the yaw_saturated test; iterations 0: no q
 *     solve step ran (max_iterations 0), the attribute keeps its value. Squares are libm's
 *     pow(x, 2.0), as Python's x ** 2 (built with pow not replaced by x * x).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <errno.h>
#include <math.h>

static const double PI = 3.141592653589793;
static const double TWO_OVER_PI = 2.0 / 3.141592653589793;
static const double SIGMA[4] = {-1.0, 1.0, -1.0, 1.0};
static const double CHI[4] = {1.0, 1.0, -1.0, -1.0};

/* Python's min(a, b): a unless b < a; max(a, b): a unless b > a. */
static inline double py_min(double a, double b) { return b < a ? b : a; }
static inline double py_max(double a, double b) { return b > a ? b : a; }

static int zero_division(void) {
    PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero");
    return -1;
}

/* tyre.inverse_slip; has_guess 0 is guess=None. Returns 0, or -1 with an exception set. */
static int inverse_slip_c(double f, double s_y, double k_s, int has_guess, double guess,
                          double tol_mps, long max_iter, double out[3]) {
    double sign = f >= 0.0 ? 1.0 : -1.0;
    double fa = fabs(f);
    if (fa >= 1.0) {
        char *text = PyOS_double_to_string(f, 'r', 0, Py_DTSF_ADD_DOT_0, NULL);
        if (text == NULL) return -1;
        PyErr_Format(PyExc_ValueError, "inverse_slip: |f| must be < 1, got %s", text);
        PyMem_Free(text);
        return -1;
    }
    double s_y2 = s_y * s_y;
    double k2 = k_s * k_s;
    double lower = tan(0.5 * PI * fa) / k_s;
    double x = lower;
    if (has_guess && sign * guess > lower) x = sign * guess;
    double g = 0.0, dsf = 0.0, a = 0.0;
    for (long it = 0; it < max_iter; it++) {
        double a2 = x * x + s_y2;
        a = sqrt(a2);
        double x_new;
        if (a < 1e-12) {
            g = dsf = TWO_OVER_PI * k_s;
            x_new = fa / g;
        } else {
            g = TWO_OVER_PI * atan(k_s * a) / a;
            dsf = TWO_OVER_PI * k_s / (1.0 + k2 * a2);
            double den = dsf * x * x + g * s_y2;
            if (den == 0.0) return zero_division();
            x_new = x - (g * x - fa) * a2 / den;
        }
        if (x_new < lower) x_new = lower;
        if (fabs(x_new - x) < tol_mps) break;
        x = x_new;
    }
    double dfy_dfx;
    if (a > 1e-12) {
        double dg = (dsf - g) / a;
        double den = a * g + dg * x * x;
        if (den == 0.0) return zero_division();
        dfy_dfx = dg * x * s_y / den;
    } else {
        dfy_dfx = 0.0;
    }
    out[0] = sign * x;
    out[1] = g * s_y;
    out[2] = sign * dfy_dfx;
    return 0;
}

typedef struct {
    double alpha[4], bound[4], s_y[4], norm[4];
    double force[4], slip[4], lateral[4], dfy[4], dfdq[4];
    double lateral_moment, half_b, half_l, k_s, slip_tol, yaw_tol, saturation_tol;
    long slip_max_iter, max_iter;
    int compensate;
} Allocation;

/* ControlAllocation._wheel_forces */
static void wheel_forces(Allocation *al, double v1, double q) {
    const int fronts[2] = {0, 1}, rears[2] = {2, 3};
    const double sides[2] = {v1 / 2 - q, v1 / 2 + q}, sigs[2] = {-1.0, 1.0};
    for (int k = 0; k < 2; k++) {
        int front = fronts[k], rear = rears[k];
        double side = sides[k], sig = sigs[k];
        double ff = al->alpha[front] * side, fr = al->alpha[rear] * side;
        double df = sig * al->alpha[front], dr = sig * al->alpha[rear];
        double bf = al->bound[front], br = al->bound[rear];
        if (fabs(ff) > bf) {
            fr += ff - copysign(bf, ff);
            ff = copysign(bf, ff);
            df = 0.0;
            dr = sig;
        }
        if (fabs(fr) > br) {
            double excess = fr - copysign(br, fr);
            fr = copysign(br, fr);
            dr = 0.0;
            if (fabs(ff) < bf) {
                ff = py_max(-bf, py_min(bf, ff + excess));
                df = fabs(ff) < bf ? sig : 0.0;
            }
        }
        al->force[front] = ff;
        al->force[rear] = fr;
        al->dfdq[front] = df;
        al->dfdq[rear] = dr;
    }
}

/* ControlAllocation._yaw: the yaw moment and its derivative in q. */
static int yaw(Allocation *al, double *moment_out, double *deriv_out) {
    double hb = al->half_b, hl = al->half_l;
    double moment = 0.0, deriv = 0.0, lat = 0.0;
    for (int i = 0; i < 4; i++) {
        double f = al->force[i] / al->norm[i];
        if (al->norm[i] == 0.0) return zero_division();
        double out[3];
        if (inverse_slip_c(f, al->s_y[i], al->k_s, 1, al->slip[i], al->slip_tol,
                           al->slip_max_iter, out))
            return -1;
        al->slip[i] = out[0];
        al->lateral[i] = out[1] * al->norm[i];
        al->dfy[i] = out[2];
        if (al->compensate) {
            lat += CHI[i] * hl * al->lateral[i];
            deriv += al->dfdq[i] * (SIGMA[i] * hb + CHI[i] * hl * out[2]);
        } else {
            deriv += al->dfdq[i] * SIGMA[i] * hb;
        }
        moment += SIGMA[i] * hb * al->force[i];
    }
    al->lateral_moment = lat;
    *moment_out = moment + lat;
    *deriv_out = deriv;
    return 0;
}

/* ControlAllocation._solve_q; *iterations is the last step's number (0: none ran). */
static int solve_q(Allocation *al, double v1, double u_phi, double q_max, double *q_out,
                   long *iterations) {
    double lo = -q_max, hi = q_max;
    int have_lo = 0, have_hi = 0;
    double q = py_min(py_max((u_phi - al->lateral_moment) / (2 * al->half_b), lo), hi);
    double best_q = q, best_g = INFINITY;
    *iterations = 0;
    for (long it = 1; it < al->max_iter + 1; it++) {
        *iterations = it;
        wheel_forces(al, v1, q);
        double yaw_moment, deriv;
        if (yaw(al, &yaw_moment, &deriv)) return -1;
        double g = yaw_moment - u_phi;
        if (fabs(g) < fabs(best_g)) {
            best_q = q;
            best_g = g;
        }
        if (fabs(g) < al->yaw_tol) {
            *q_out = q;
            return 0;
        }
        if (g < 0) {
            lo = q;
            have_lo = 1;
        } else {
            hi = q;
            have_hi = 1;
        }
        double q_new = deriv > 1e-9 ? q - g / deriv : NAN;
        if (!(lo < q_new && q_new < hi)) {
            if (!have_lo && lo == -q_max && q != lo)
                q_new = lo;
            else if (!have_hi && hi == q_max && q != hi)
                q_new = hi;
            else
                q_new = 0.5 * (lo + hi);
        }
        if (hi - lo < 1e-9) break;
        q = q_new;
    }
    if (best_q != q) {
        wheel_forces(al, v1, best_q);
        double yaw_moment, deriv;
        if (yaw(al, &yaw_moment, &deriv)) return -1;
    }
    *q_out = best_q;
    return 0;
}

static int read_doubles(PyObject *obj, double *out, const char *name) {
    PyObject *seq = PySequence_Fast(obj, name);
    if (seq == NULL) return -1;
    if (PySequence_Fast_GET_SIZE(seq) != 4) {
        PyErr_Format(PyExc_ValueError, "%s: need 4 values", name);
        Py_DECREF(seq);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(seq);
    for (int i = 0; i < 4; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(seq);
            return -1;
        }
    }
    Py_DECREF(seq);
    return 0;
}

static int get_double(PyObject *obj, double *out) {
    *out = PyFloat_AsDouble(obj);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

static int write_list(PyObject *list, const double *values) {
    if (!PyList_Check(list) || PyList_GET_SIZE(list) != 4) {
        PyErr_SetString(PyExc_TypeError, "solve_q: the output lists must be lists of 4");
        return -1;
    }
    for (Py_ssize_t i = 0; i < 4; i++) {
        PyObject *v = PyFloat_FromDouble(values[i]);
        if (v == NULL || PyList_SetItem(list, i, v) < 0) return -1;
    }
    return 0;
}

/* Python's x ** 2.0 for a float x (CPython's float_pow: libm pow, OverflowError on overflow). */
static int py_square(double x, double *out) {
    *out = pow(x, 2.0);
    if (isinf(*out) && isfinite(x)) {
        errno = ERANGE;
        PyErr_SetFromErrno(PyExc_OverflowError);
        return -1;
    }
    return 0;
}

static int py_divide(double a, double b, double *out) {
    if (b == 0.0) return zero_division();
    *out = a / b;
    return 0;
}

/* ControlAllocation.allocate after its argument checks: see the module comment. */
static PyObject *py_allocate(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 25) {
        PyErr_Format(PyExc_TypeError, "allocate: need 25 arguments, got %zd", nargs);
        return NULL;
    }
    Allocation al;
    double u_x, u_phi, v_y, omega, loads[4], weights[4], mu, friction_clip, torque_bound;
    if (get_double(args[0], &u_x) || get_double(args[1], &u_phi) || get_double(args[2], &v_y)
        || get_double(args[3], &omega) || read_doubles(args[4], loads, "loads_n")
        || read_doubles(args[5], weights, "weights")
        || read_doubles(args[7], al.force, "force") || read_doubles(args[8], al.slip, "slip")
        || read_doubles(args[9], al.lateral, "lateral") || read_doubles(args[10], al.dfy, "dfy")
        || read_doubles(args[11], al.dfdq, "dfdq") || get_double(args[12], &al.lateral_moment)
        || get_double(args[13], &mu) || get_double(args[14], &friction_clip)
        || get_double(args[15], &torque_bound) || get_double(args[16], &al.half_b)
        || get_double(args[17], &al.half_l) || get_double(args[18], &al.k_s)
        || get_double(args[19], &al.slip_tol))
        return NULL;
    al.slip_max_iter = PyLong_AsLong(args[20]);
    if (al.slip_max_iter == -1 && PyErr_Occurred()) return NULL;
    al.compensate = PyObject_IsTrue(args[21]);
    if (al.compensate < 0 || get_double(args[22], &al.yaw_tol)
        || get_double(args[23], &al.saturation_tol))
        return NULL;
    al.max_iter = PyLong_AsLong(args[24]);
    if (al.max_iter == -1 && PyErr_Occurred()) return NULL;
    PyObject *avail_seq = PySequence_Fast(args[6], "available");
    if (avail_seq == NULL) return NULL;
    if (PySequence_Fast_GET_SIZE(avail_seq) != 4) {
        Py_DECREF(avail_seq);
        PyErr_SetString(PyExc_ValueError, "available: need 4 values");
        return NULL;
    }
    PyObject **avail_items = PySequence_Fast_ITEMS(avail_seq);
    int avail[4];
    for (int i = 0; i < 4; i++) {
        avail[i] = PyObject_IsTrue(avail_items[i]);
        if (avail[i] < 0) {
            Py_DECREF(avail_seq);
            return NULL;
        }
    }

    double p[4];
    int failed = 0;
    for (int i = 0; i < 4 && !failed; i++) {
        double sq;
        failed = py_square(loads[i], &sq) || py_divide(sq, weights[i], &p[i]);
    }
    if (!failed)
        failed = py_divide(p[0], p[0] + p[2], &al.alpha[0])
                 || py_divide(p[1], p[1] + p[3], &al.alpha[1])
                 || py_divide(p[2], p[0] + p[2], &al.alpha[2])
                 || py_divide(p[3], p[1] + p[3], &al.alpha[3]);
    if (failed) {
        Py_DECREF(avail_seq);
        return NULL;
    }
    for (int i = 0; i < 4; i++) {
        al.norm[i] = mu * loads[i];
        al.bound[i] = avail[i] ? py_min(friction_clip * al.norm[i], torque_bound) : 0.0;
        al.s_y[i] = -(v_y + CHI[i] * al.half_l * omega);
    }
    double cap_l = al.bound[0] + al.bound[2], cap_r = al.bound[1] + al.bound[3];
    double q_max = 0.5 * (cap_l + cap_r);
    double v1 = u_x, q;
    long iterations = 0, it;
    int clipped = 0;
    failed = solve_q(&al, v1, u_phi, q_max, &q, &it);
    if (!failed) {
        if (it) iterations = it;
        double half_lo = py_max(q - cap_l, -q - cap_r), half_hi = py_min(q + cap_l, cap_r - q);
        clipped = !(half_lo - 1e-9 <= v1 / 2 && v1 / 2 <= half_hi + 1e-9);
        if (clipped) {
            failed = solve_q(&al, 0.0, u_phi, q_max, &q, &it);
            if (!failed) {
                if (it) iterations = it;
                half_lo = py_max(q - cap_l, -q - cap_r);
                half_hi = py_min(q + cap_l, cap_r - q);
                double half = half_lo <= half_hi ? py_min(py_max(v1 / 2, half_lo), half_hi)
                                                 : 0.5 * (half_lo + half_hi);
                v1 = 2 * half;
                failed = solve_q(&al, v1, u_phi, q_max, &q, &it);
                if (!failed && it) iterations = it;
            }
        }
    }
    /* the lists hold what the Python methods had written when they stopped (raised or not) */
    if (write_list(args[7], al.force) || write_list(args[8], al.slip)
        || write_list(args[9], al.lateral) || write_list(args[10], al.dfy)
        || write_list(args[11], al.dfdq) || failed) {
        Py_DECREF(avail_seq);
        return NULL;
    }
    double yaw_moment = 0.0;
    for (int i = 0; i < 4; i++) yaw_moment += SIGMA[i] * al.half_b * al.force[i];
    double residual = yaw_moment + al.lateral_moment - u_phi;
    int yaw_saturated = fabs(residual) > py_max(10 * al.saturation_tol, 1e-6);
    PyObject *bound = PyList_New(4), *saturated = PyList_New(4);
    if (bound == NULL || saturated == NULL) goto error;
    for (int i = 0; i < 4; i++) {
        PyObject *b = PyFloat_FromDouble(al.bound[i]);
        if (b == NULL) goto error;
        PyList_SET_ITEM(bound, i, b);
        /* `avail[i] and abs(F_i) >= bound_i (1 - 1e-9)`: the flag itself when it is false */
        PyObject *flag = avail[i] ? PyBool_FromLong(fabs(al.force[i]) >= al.bound[i] * (1 - 1e-9))
                                  : Py_NewRef(avail_items[i]);
        PyList_SET_ITEM(saturated, i, flag);
    }
    Py_DECREF(avail_seq);
    return Py_BuildValue("(NdNdNNdl)", bound, q, PyBool_FromLong(clipped), residual,
                         PyBool_FromLong(yaw_saturated), saturated, al.lateral_moment, iterations);
error:
    Py_XDECREF(bound);
    Py_XDECREF(saturated);
    Py_DECREF(avail_seq);
    return NULL;
}

/* ControlAllocation.loads' filter step: None if vals are not 4 finite loads >= 0. */
static PyObject *py_filter_loads(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "filter_loads: need 5 arguments, got %zd", nargs);
        return NULL;
    }
    double vals[4], est[4], stat, gain, floor;
    if (read_doubles(args[0], vals, "vals") || get_double(args[2], &stat)
        || get_double(args[3], &gain) || get_double(args[4], &floor))
        return NULL;
    for (int i = 0; i < 4; i++)
        if (!(0.0 <= vals[i] && vals[i] < INFINITY)) Py_RETURN_NONE; /* NaN fails both */
    PyObject *est_list = args[1];
    if (est_list == Py_None) {
        est_list = PyList_New(4);
        if (est_list == NULL) return NULL;
        for (int i = 0; i < 4; i++) {
            est[i] = stat;
            PyList_SET_ITEM(est_list, i, PyFloat_FromDouble(stat));
            if (PyList_GET_ITEM(est_list, i) == NULL) {
                Py_DECREF(est_list);
                return NULL;
            }
        }
    } else {
        if (read_doubles(est_list, est, "estimate")) return NULL;
        Py_INCREF(est_list);
    }
    double out[4];
    for (int i = 0; i < 4; i++) {
        est[i] += gain * (vals[i] - est[i]);
        out[i] = py_max(est[i], floor);
    }
    PyObject *out_list = PyList_New(4);
    if (out_list == NULL || write_list(est_list, est)) goto error;
    for (int i = 0; i < 4; i++) {
        PyObject *v = PyFloat_FromDouble(out[i]);
        if (v == NULL) goto error;
        PyList_SET_ITEM(out_list, i, v);
    }
    return Py_BuildValue("(NN)", est_list, out_list);
error:
    Py_XDECREF(out_list);
    Py_DECREF(est_list);
    return NULL;
}

static PyObject *py_inverse_slip(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 6) {
        PyErr_Format(PyExc_TypeError, "inverse_slip: need 6 arguments, got %zd", nargs);
        return NULL;
    }
    double f, s_y, k_s, guess = 0.0, tol;
    int has_guess = args[3] != Py_None;
    if (get_double(args[0], &f) || get_double(args[1], &s_y) || get_double(args[2], &k_s)
        || (has_guess && get_double(args[3], &guess)) || get_double(args[4], &tol))
        return NULL;
    long max_iter = PyLong_AsLong(args[5]);
    if (max_iter == -1 && PyErr_Occurred()) return NULL;
    double out[3];
    if (inverse_slip_c(f, s_y, k_s, has_guess, guess, tol, max_iter, out)) return NULL;
    return Py_BuildValue("(ddd)", out[0], out[1], out[2]);
}

/* The floats of a list of exactly 4, or 0 (no exception) where it is not one. */
static int exact4(PyObject *obj, double *out) {
    if (!PyList_Check(obj) || PyList_GET_SIZE(obj) != 4) return 0;
    for (int i = 0; i < 4; i++) {
        PyObject *item = PyList_GET_ITEM(obj, i);
        if (!PyFloat_CheckExact(item)) return 0;
        out[i] = PyFloat_AS_DOUBLE(item);
    }
    return 1;
}

/* TyreModelTrust.predicted_lateral_accel (controllers/model_trust.py), compiled: the same
 * operations in the same order (the tyre model's lateral force per wheel, its sum, over m,
 * minus omega v_x). Returns the float, or None where the Python method must say: an input
 * is not a float (or a list of 4 floats) or not finite, m is zero (ZeroDivisionError), or the
 * result is not finite (a NaN on the way: its sign bit is Python's evaluation order's).
 *
 * lateral_accel(slip_x, v_y, v_x, omega, friction, loads, (k_s, G(0), m, x_0, ..., x_3)) */
static PyObject *py_lateral_accel(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "lateral_accel: need 7 arguments, got %zd", nargs);
        return NULL;
    }
    double slip[4], loads[4], k[7], x[4];
    PyObject *consts = args[6];
    if (!exact4(args[0], slip) || !exact4(args[5], loads) || !PyTuple_Check(consts)
        || PyTuple_GET_SIZE(consts) != 7)
        Py_RETURN_NONE;
    for (int n = 1; n <= 4; n++) {
        if (!PyFloat_CheckExact(args[n])) Py_RETURN_NONE;
        x[n - 1] = PyFloat_AS_DOUBLE(args[n]);
    }
    for (int n = 0; n < 7; n++) {
        PyObject *item = PyTuple_GET_ITEM(consts, n);
        if (!PyFloat_CheckExact(item)) Py_RETURN_NONE;
        k[n] = PyFloat_AS_DOUBLE(item);
    }
    const double v_y = x[0], v_x = x[1], omega = x[2], friction = x[3];
    const double k_s = k[0], g0 = k[1], m = k[2];
    for (int i = 0; i < 4; i++)
        if (!isfinite(slip[i]) || !isfinite(loads[i]) || !isfinite(x[i])) Py_RETURN_NONE;
    if (m == 0.0) Py_RETURN_NONE;
    double total = 0.0;
    for (int i = 0; i < 4; i++) {
        const double s_x = slip[i];
        const double s_y = -(v_y + k[3 + i] * omega);
        const double a = sqrt(s_x * s_x + s_y * s_y);
        const double g = a > 1e-12 ? TWO_OVER_PI * atan(k_s * a) / a : g0;
        total += g * s_y * friction * loads[i];
    }
    const double out = total / m - omega * v_x;
    if (!isfinite(out)) Py_RETURN_NONE;
    return PyFloat_FromDouble(out);
}

static PyMethodDef methods[] = {
    {"lateral_accel", (PyCFunction)(void (*)(void))py_lateral_accel, METH_FASTCALL,
     "TyreModelTrust.predicted_lateral_accel, compiled; None where Python must say."},
    {"allocate", (PyCFunction)(void (*)(void))py_allocate, METH_FASTCALL,
     "ControlAllocation.allocate, compiled (see the source)."},
    {"filter_loads", (PyCFunction)(void (*)(void))py_filter_loads, METH_FASTCALL,
     "ControlAllocation.loads' filter step, compiled (see the source)."},
    {"inverse_slip", (PyCFunction)(void (*)(void))py_inverse_slip, METH_FASTCALL,
     "tyre.inverse_slip, compiled (see the source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_allocation_native",
    "ControlAllocation.allocate and its load filter, compiled (ssmr_mj.controllers.allocation).",
    -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__allocation_native(void) { return PyModule_Create(&module_def); }
