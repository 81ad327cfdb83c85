/* The belt-drive ARC's control period in C: BeltArc.step's loop over the four wheels,
 * operation for operation.
 *
 * Each expression is the Python one with the same floating-point operations in the same order
 * (left to right, as Python evaluates them), built with -ffp-contract=off (no fused
 * multiply-add), calling the same libm atan as Python's math module, and with Python's
 * min/max/abs/copysign/sum semantics (NaN included): the numbers are the Python code's, bit for
 * bit (tests/plants/test_native_kernels.py runs both). Where Python would raise (a division by
 * zero) this raises the same exception, with the state lists as Python leaves them. The encoder
 * check is called for each wheel in the Python order: its healthy path compiled (check_update),
 * its recovery and detections (messages, counters) the Python methods.
 *
 * step(force, slip, v_x, omega, angle, speed, command, a_x, a_w, hold, filt, slip_gain,
 *      started, state, out, adaptation, steps, update, resynced, consts) -> None
 *     force, slip, angle, speed: sequences of 4 floats (F_xi*, s_x*, theta_i, thetadot_i);
 *     command: thetaddot_d from (a_x, a_w) (else from the measured speeds); hold: None or 4
 *     flags; filt, slip_gain: the two filter gains; started: not the first step;
 *     state: (slip_f, slip_rate, ref_w, ref_a, ref_acc), lists of 4, updated in place;
 *     out: (saturated, torque, sliding), lists of 4, written; adaptation: the 4
 *     ProjectedAdaptation objects (estimate, lower, upper, projected read and written);
 *     steps: ((j, T_s Gamma_j), ...) of the adapted parameters; update: EncoderCheck.update,
 *     or EncoderCheck's native context (check_update below: the same method compiled);
 *     resynced: EncoderCheck.resynced; consts: (T_s, T_s / 2, r, k, c_th, k_r, w0, tau_max,
 *     max_angle_error, sigma_0 b/2, ..., sigma_3 b/2).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

static const double TWO_OVER_PI = 2.0 / 3.141592653589793;

static PyObject *s_estimate, *s_gain, *s_lower, *s_upper, *s_projected;

static int get_double(PyObject *obj, double *out) {
    *out = PyFloat_AsDouble(obj);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* Python's a / b for floats: ZeroDivisionError when b is zero. */
static int py_divide(double a, double b, double *out) {
    if (b == 0.0) {
        PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero");
        return -1;
    }
    *out = a / b;
    return 0;
}

/* The 4 items of a list (borrowed), or -1 with TypeError. */
static int list4(PyObject *obj, PyObject ***items, const char *name) {
    if (!PyList_Check(obj) || PyList_GET_SIZE(obj) != 4) {
        PyErr_Format(PyExc_TypeError, "belt step: %s must be a list of 4", name);
        return -1;
    }
    *items = ((PyListObject *)obj)->ob_item;
    return 0;
}

static int read_list(PyObject *obj, double *out, const char *name) {
    PyObject **items;
    if (list4(obj, &items, name)) return -1;
    for (int i = 0; i < 4; i++)
        if (get_double(items[i], &out[i])) return -1;
    return 0;
}

/* list[i] = value (a new float). */
static int set_float(PyObject *list, Py_ssize_t i, double value) {
    PyObject *v = PyFloat_FromDouble(value);
    if (v == NULL) return -1;
    return PyList_SetItem(list, i, v); /* steals v */
}

static int write_list(PyObject *list, const double *values) {
    for (int i = 0; i < 4; i++)
        if (set_float(list, i, values[i])) return -1;
    return 0;
}

/* The sequence's 4 items as a fast sequence (new reference) and their values. */
static PyObject *read_seq(PyObject *obj, double *out, const char *name) {
    PyObject *seq = PySequence_Fast(obj, name);
    if (seq == NULL) return NULL;
    if (PySequence_Fast_GET_SIZE(seq) < 4) {
        Py_DECREF(seq);
        PyErr_Format(PyExc_IndexError, "belt step: %s has fewer than 4 values", name);
        return NULL;
    }
    PyObject **items = PySequence_Fast_ITEMS(seq);
    for (int i = 0; i < 4; i++) {
        if (get_double(items[i], &out[i])) {
            Py_DECREF(seq);
            return NULL;
        }
    }
    return seq;
}

/* One adaptation step of wheel ad's estimate (ProjectedAdaptation.update, the Gamma_j != 0). */
static int adapt(PyObject *ad, PyObject *est, double *e, PyObject *steps, const double *eta) {
    PyObject *lower = PyObject_GetAttr(ad, s_lower);
    PyObject *upper = lower ? PyObject_GetAttr(ad, s_upper) : NULL;
    PyObject *proj = upper ? PyObject_GetAttr(ad, s_projected) : NULL;
    int failed = proj == NULL;
    Py_ssize_t n = failed ? 0 : PyTuple_GET_SIZE(steps);
    for (Py_ssize_t s = 0; s < n && !failed; s++) {
        PyObject *pair = PyTuple_GET_ITEM(steps, s);
        long j = PyLong_AsLong(PyTuple_GET_ITEM(pair, 0));
        double ts_gain, lo, hi;
        if ((j == -1 && PyErr_Occurred()) || get_double(PyTuple_GET_ITEM(pair, 1), &ts_gain)) {
            failed = 1;
            break;
        }
        if (get_double(PyList_GET_ITEM(lower, j), &lo)
            || get_double(PyList_GET_ITEM(upper, j), &hi)) {
            failed = 1;
            break;
        }
        double value = e[j] + ts_gain * eta[j];
        int at_bound = 1;
        if (value < lo)
            value = lo;
        else if (value > hi)
            value = hi;
        else
            at_bound = 0;
        e[j] = value;
        failed = PyList_SetItem(proj, j, Py_NewRef(at_bound ? Py_True : Py_False))
                 || set_float(est, j, value);
    }
    Py_XDECREF(lower);
    Py_XDECREF(upper);
    Py_XDECREF(proj);
    return failed ? -1 : 0;
}

/* EncoderCheck.update, compiled up to its verdict's rare paths: the healthy reading's
 * bookkeeping and stall test here, operation for operation, the recovery (_recover) and a
 * detection (_judge) called back with the state as the Python method leaves it for them.
 * context: ((last, frozen, last_speed, filled, moves, integral, bad, resynced),
 *           (enabled, frozen_tol, min_reference, frozen_periods, stall_periods,
 *            stall_min_motion, stall_fraction, lazy_sums, jump_bound, period_s),
 *           _recover, _judge, math.fsum)
 * Returns 1 (use the reading), 0 (bad) or -1 with an exception set. */
typedef struct {
    PyObject *last, *frozen, *last_speed, *filled, *moves, *integral, *bad, *resynced;
    PyObject *recover, *judge, *fsum;
    int enabled, lazy;
    long frozen_periods, w;
    double frozen_tol, min_ref, stall_min, stall_fraction, jump_bound, period;
} Check;

static int check_context(PyObject *ctx, Check *c) {
    if (!PyTuple_Check(ctx) || PyTuple_GET_SIZE(ctx) != 5) goto bad;
    PyObject *lists = PyTuple_GET_ITEM(ctx, 0), *k = PyTuple_GET_ITEM(ctx, 1);
    if (!PyTuple_Check(lists) || PyTuple_GET_SIZE(lists) != 8 || !PyTuple_Check(k)
        || PyTuple_GET_SIZE(k) != 10)
        goto bad;
    PyObject **l = &c->last;
    for (int n = 0; n < 8; n++) {
        l[n] = PyTuple_GET_ITEM(lists, n);
        if (!PyList_Check(l[n]) || PyList_GET_SIZE(l[n]) != 4) goto bad;
    }
    for (int n = 0; n < 4; n++)
        if (!PyList_Check(PyList_GET_ITEM(c->moves, n))
            || !PyList_Check(PyList_GET_ITEM(c->integral, n)))
            goto bad;
    c->recover = PyTuple_GET_ITEM(ctx, 2);
    c->judge = PyTuple_GET_ITEM(ctx, 3);
    c->fsum = PyTuple_GET_ITEM(ctx, 4);
    c->enabled = PyObject_IsTrue(PyTuple_GET_ITEM(k, 0));
    c->lazy = PyObject_IsTrue(PyTuple_GET_ITEM(k, 7));
    if (c->enabled < 0 || c->lazy < 0) return -1;
    c->frozen_periods = PyLong_AsLong(PyTuple_GET_ITEM(k, 3));
    c->w = PyLong_AsLong(PyTuple_GET_ITEM(k, 4));
    if (PyErr_Occurred()) return -1;
    if (c->w < 1) goto bad;
    if (get_double(PyTuple_GET_ITEM(k, 1), &c->frozen_tol)
        || get_double(PyTuple_GET_ITEM(k, 2), &c->min_ref)
        || get_double(PyTuple_GET_ITEM(k, 5), &c->stall_min)
        || get_double(PyTuple_GET_ITEM(k, 6), &c->stall_fraction)
        || get_double(PyTuple_GET_ITEM(k, 8), &c->jump_bound)
        || get_double(PyTuple_GET_ITEM(k, 9), &c->period))
        return -1;
    return 0;
bad:
    PyErr_SetString(PyExc_TypeError, "belt step: bad encoder check context");
    return -1;
}

/* The verdict of a Python callback f(i, step, reference_speed[, jump, moved, says]). */
static int call_verdict(PyObject *f, int i, double step, double wd, int n, int jump, double moved,
                        double says) {
    PyObject *a[6] = {PyLong_FromLong(i), PyFloat_FromDouble(step), PyFloat_FromDouble(wd),
                      Py_NewRef(jump ? Py_True : Py_False), PyFloat_FromDouble(moved),
                      PyFloat_FromDouble(says)};
    int result = -1;
    if (a[0] && a[1] && a[2] && a[4] && a[5]) {
        PyObject *verdict = PyObject_Vectorcall(f, a, n, NULL);
        if (verdict != NULL) {
            result = PyObject_IsTrue(verdict);
            Py_DECREF(verdict);
        }
    }
    for (int j = 0; j < 6; j++) Py_XDECREF(a[j]);
    return result;
}

/* math.fsum of a list of finite floats, compiled: CPython's own algorithm
 * (Modules/mathmodule.c: Shewchuk's partials, then their sum from the top with its half-even
 * fix across partials), the same operations in the same order, so the same correctly rounded
 * value. Returns 1 with *out set; 0 where it cannot say: more than FSUM_MAX items, an item
 * that is not a float or not finite, or a partial that overflows (math.fsum's special values
 * and OverflowError: the caller then asks math.fsum itself). */
#define FSUM_MAX 1024
static int fsum_fast(PyObject *list, double *out) {
    const Py_ssize_t len = PyList_GET_SIZE(list);
    if (len > FSUM_MAX) return 0;
    double p[FSUM_MAX]; /* at most one partial per item */
    Py_ssize_t n = 0;
    for (Py_ssize_t k = 0; k < len; k++) {
        PyObject *item = PyList_GET_ITEM(list, k);
        if (!PyFloat_CheckExact(item)) return 0;
        double x = PyFloat_AS_DOUBLE(item);
        if (!isfinite(x)) return 0;
        Py_ssize_t i = 0;
        for (Py_ssize_t j = 0; j < n; j++) { /* for y in partials */
            double y = p[j];
            if (fabs(x) < fabs(y)) {
                const double t = x;
                x = y;
                y = t;
            }
            const double hi = x + y, yr = hi - x, lo = y - yr;
            if (lo != 0.0) p[i++] = lo;
            x = hi;
        }
        n = i; /* partials[i:] = [x] */
        if (x != 0.0) {
            if (!isfinite(x)) return 0; /* intermediate overflow */
            p[n++] = x;
        }
    }
    double hi = 0.0, lo = 0.0;
    if (n > 0) {
        hi = p[--n];
        while (n > 0) { /* from the top, until the sum is inexact */
            const double x = hi, y = p[--n];
            hi = x + y;
            const double yr = hi - x;
            lo = y - yr;
            if (lo != 0.0) break;
        }
        /* half-even rounding across partials (sum([1e-16, 1, 1e16]) rounds up) */
        if (n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0))) {
            const double y = lo * 2.0, x = hi + y, yr = x - hi;
            if (y == yr) hi = x;
        }
    }
    *out = hi;
    return 1;
}

static int fsum_of(PyObject *fsum, PyObject *list, double *out) {
    if (PyList_Check(list) && fsum_fast(list, out)) return 0;
    PyObject *total = PyObject_CallOneArg(fsum, list);
    if (total == NULL) return -1;
    int failed = get_double(total, out);
    Py_DECREF(total);
    return failed;
}

static int check_update(Check *c, int i, PyObject *angle_obj, double angle, double wd,
                        PyObject *speed_obj, double speed) {
    if (PyList_SetItem(c->resynced, i, Py_NewRef(Py_False))) return -1;
    PyObject *last_obj = Py_NewRef(PyList_GET_ITEM(c->last, i));
    if (PyList_SetItem(c->last, i, Py_NewRef(angle_obj))) {
        Py_DECREF(last_obj);
        return -1;
    }
    if (!c->enabled || last_obj == Py_None) {
        Py_DECREF(last_obj);
        return 1;
    }
    double last;
    int failed = get_double(last_obj, &last);
    Py_DECREF(last_obj);
    if (failed) return -1;
    const double step = angle - last;
    int bad = PyObject_IsTrue(PyList_GET_ITEM(c->bad, i));
    if (bad < 0) return -1;
    if (bad) return call_verdict(c->recover, i, step, wd, 3, 0, 0.0, 0.0);
    long frozen = PyLong_AsLong(PyList_GET_ITEM(c->frozen, i));
    if (frozen == -1 && PyErr_Occurred()) return -1;
    if (fabs(step) <= c->frozen_tol && fabs(wd) >= c->min_ref)
        frozen += 1;
    else
        frozen = 0;
    if (PyList_SetItem(c->frozen, i, PyLong_FromLong(frozen))) return -1;
    double last_speed;
    if (get_double(PyList_GET_ITEM(c->last_speed, i), &last_speed)) return -1;
    if (PyList_SetItem(c->last_speed, i, Py_NewRef(speed_obj))) return -1;
    long filled = PyLong_AsLong(PyList_GET_ITEM(c->filled, i));
    if (filled == -1 && PyErr_Occurred()) return -1;
    PyObject *moves = PyList_GET_ITEM(c->moves, i), *integral = PyList_GET_ITEM(c->integral, i);
    Py_ssize_t slot = filled % c->w;
    if (slot < 0 || slot >= PyList_GET_SIZE(moves) || slot >= PyList_GET_SIZE(integral)) {
        PyErr_SetString(PyExc_IndexError, "list assignment index out of range");
        return -1;
    }
    if (set_float(moves, slot, step) || set_float(integral, slot, 0.5 * (speed + last_speed) * c->period))
        return -1;
    filled += 1;
    if (PyList_SetItem(c->filled, i, PyLong_FromLong(filled))) return -1;
    const int jump = fabs(step) > c->jump_bound;
    double moved, says;
    if (!(jump || frozen >= c->frozen_periods) && c->lazy) {
        if (filled < c->w) return 1;
        if (fsum_of(c->fsum, integral, &says)) return -1;
        if (!(fabs(says) >= c->stall_min)) return 1;
        if (fsum_of(c->fsum, moves, &moved)) return -1;
        if (!(moved * copysign(1.0, says) < c->stall_fraction * fabs(says))) return 1;
        return call_verdict(c->judge, i, step, wd, 6, jump, moved, says);
    }
    if (filled < c->w) return call_verdict(c->judge, i, step, wd, 6, jump, 0.0, 0.0);
    if (fsum_of(c->fsum, moves, &moved) || fsum_of(c->fsum, integral, &says)) return -1;
    return call_verdict(c->judge, i, step, wd, 6, jump, moved, says);
}

static PyObject *py_step(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 20) {
        PyErr_Format(PyExc_TypeError, "step: need 20 arguments, got %zd", nargs);
        return NULL;
    }
    double force[4], slip[4], angle[4], speed[4], v_x, omega, a_x = 0.0, a_w = 0.0, filt,
        slip_gain, c[18];
    int command = PyObject_IsTrue(args[6]);
    int started = PyObject_IsTrue(args[12]);
    if (command < 0 || started < 0) return NULL;
    PyObject *state = args[13], *out = args[14], *adaptation = args[15], *steps = args[16];
    PyObject *update = args[17], *resynced = args[18], *consts = args[19], *hold = args[9];
    if (!PyTuple_Check(state) || PyTuple_GET_SIZE(state) != 5 || !PyTuple_Check(out)
        || PyTuple_GET_SIZE(out) != 3 || !PyTuple_Check(consts) || PyTuple_GET_SIZE(consts) != 13
        || !PyTuple_Check(steps) || !PyList_Check(adaptation) || PyList_GET_SIZE(adaptation) != 4
        || !PyList_Check(resynced) || PyList_GET_SIZE(resynced) != 4) {
        PyErr_SetString(PyExc_TypeError, "step: bad state, out, consts, steps or adaptation");
        return NULL;
    }
    for (int n = 0; n < 13; n++)
        if (get_double(PyTuple_GET_ITEM(consts, n), &c[n])) return NULL;
    /* update: EncoderCheck.update, or its context tuple (the compiled check above) */
    Check chk;
    const int native_check = PyTuple_Check(update);
    if (native_check && check_context(update, &chk)) return NULL;
    const double ts = c[0], half_ts = c[1], r = c[2], k = c[3], c_th = c[4], k_r = c[5],
                 w0 = c[6], lim = c[7], max_e = c[8];
    const double *sigma_half_b = &c[9];
    const double neg_lim = -lim;
    if (get_double(args[2], &v_x) || get_double(args[3], &omega) || get_double(args[10], &filt)
        || get_double(args[11], &slip_gain))
        return NULL;
    if (command && (get_double(args[7], &a_x) || get_double(args[8], &a_w))) return NULL;
    double slip_f[4], slip_rate[4], ref_w[4], ref_a[4], ref_acc[4];
    PyObject *l_slip_f = PyTuple_GET_ITEM(state, 0), *l_rate = PyTuple_GET_ITEM(state, 1),
             *l_ref_w = PyTuple_GET_ITEM(state, 2), *l_ref_a = PyTuple_GET_ITEM(state, 3),
             *l_ref_acc = PyTuple_GET_ITEM(state, 4);
    PyObject *l_sat = PyTuple_GET_ITEM(out, 0), *l_torque = PyTuple_GET_ITEM(out, 1),
             *l_sliding = PyTuple_GET_ITEM(out, 2);
    PyObject **unused;
    if (read_list(l_slip_f, slip_f, "slip_f") || read_list(l_rate, slip_rate, "slip_rate")
        || read_list(l_ref_w, ref_w, "ref_w") || read_list(l_ref_a, ref_a, "ref_a")
        || read_list(l_ref_acc, ref_acc, "ref_acc") || list4(l_sat, &unused, "saturated")
        || list4(l_torque, &unused, "torque") || list4(l_sliding, &unused, "sliding"))
        return NULL;
    PyObject *force_seq = read_seq(args[0], force, "force_n");
    if (force_seq == NULL) return NULL;
    PyObject *slip_seq = read_seq(args[1], slip, "slip_mps");
    PyObject *angle_seq = slip_seq ? read_seq(args[4], angle, "angle_rad") : NULL;
    PyObject *speed_seq = angle_seq ? read_seq(args[5], speed, "speed_radps") : NULL;
    int failed = speed_seq == NULL;
    for (int i = 0; i < 4 && !failed; i++) {
        const double sb = sigma_half_b[i];
        double sf, rate, wd = 0.0, q = 0.0;
        if (started) {
            double old = slip_f[i];
            slip_f[i] = sf = old + slip_gain * (slip[i] - old);
            if (py_divide(sf - old, ts, &q)) goto fail;
            slip_rate[i] = rate = slip_rate[i] + filt * (q - slip_rate[i]);
        } else {
            slip_f[i] = sf = slip[i];
            slip_rate[i] = rate = 0.0;
        }
        if (py_divide(v_x + sb * omega + sf, r, &wd)) goto fail;
        if (command && py_divide(a_x + sb * a_w + rate, r, &ref_acc[i])) goto fail;
        const double th = angle[i];
        if (started) {
            ref_a[i] += half_ts * (wd + ref_w[i]);
            if (!command) {
                if (py_divide(wd - ref_w[i], ts, &q)) goto fail;
                ref_acc[i] += filt * (q - ref_acc[i]);
            }
        } else {
            ref_a[i] = th;
            if (!command) ref_acc[i] = 0.0;
        }
        ref_w[i] = wd;
        const double w = speed[i];
        /* update(i, angle_rad[i], wd, speed_radps[i]), the reading's own objects */
        int good;
        if (native_check) {
            good = check_update(&chk, i, PySequence_Fast_ITEMS(angle_seq)[i], th, wd,
                                PySequence_Fast_ITEMS(speed_seq)[i], w);
        } else {
            PyObject *call_args[4];
            call_args[0] = PyLong_FromLong(i);
            call_args[1] = PySequence_Fast_ITEMS(angle_seq)[i];
            call_args[2] = PyFloat_FromDouble(wd);
            call_args[3] = PySequence_Fast_ITEMS(speed_seq)[i];
            PyObject *verdict = NULL;
            if (call_args[0] != NULL && call_args[2] != NULL)
                verdict = PyObject_Vectorcall(update, call_args, 4, NULL);
            Py_XDECREF(call_args[0]);
            Py_XDECREF(call_args[2]);
            if (verdict == NULL) goto fail;
            good = PyObject_IsTrue(verdict);
            Py_DECREF(verdict);
        }
        if (good < 0) goto fail;
        PyObject *ad = PyList_GET_ITEM(adaptation, i);
        PyObject *est = PyObject_GetAttr(ad, s_estimate);
        if (est == NULL) goto fail;
        double e[4];
        if (read_list(est, e, "estimate")) {
            Py_DECREF(est);
            goto fail;
        }
        double tau = 0.0, wheel_torque;
        if (!good) {
            /* Bad reading: feed-forward only (sum(p * q ...) adds from 0.0, left to right) */
            double atan_arg = 0.0;
            if (py_divide(wd, w0, &atan_arg)) {
                Py_DECREF(est);
                goto fail;
            }
            const double psi[4] = {ref_acc[i], TWO_OVER_PI * atan(atan_arg), wd, 1.0};
            double dot = 0.0;
            for (int j = 0; j < 4; j++) dot += psi[j] * e[j];
            Py_DECREF(est);
            if (py_divide(r * force[i] + dot, k, &tau)) goto fail;
            double clipped = neg_lim > tau ? neg_lim : tau; /* max(tau, -lim) */
            clipped = lim < clipped ? lim : clipped;         /* min(., lim) */
            if (PyList_SetItem(l_sat, i, PyBool_FromLong(fabs(tau) > lim))
                || set_float(l_torque, i, clipped) || set_float(l_sliding, i, 0.0)) {
                goto fail;
            }
            continue;
        }
        int resync = PyObject_IsTrue(PyList_GET_ITEM(resynced, i));
        if (resync < 0) {
            Py_DECREF(est);
            goto fail;
        }
        if (resync) ref_a[i] = th;
        double err = th - ref_a[i];
        if (fabs(err) > max_e) {
            err = copysign(max_e, err);
            ref_a[i] = th - err;
        }
        const double ed = w - wd;
        const double s_th = ed + c_th * err;
        const double psi0 = ref_acc[i] - c_th * ed;
        double atan_arg = 0.0;
        if (py_divide(w, w0, &atan_arg)) {
            Py_DECREF(est);
            goto fail;
        }
        const double psi1 = TWO_OVER_PI * atan(atan_arg);
        wheel_torque = r * force[i] + psi0 * e[0] + psi1 * e[1] + w * e[2] + 1.0 * e[3] - k_r * s_th;
        if (py_divide(wheel_torque, k, &tau)) {
            Py_DECREF(est);
            goto fail;
        }
        double clipped = neg_lim > tau ? neg_lim : tau;
        clipped = lim < clipped ? lim : clipped;
        if (PyList_SetItem(l_sat, i, PyBool_FromLong(fabs(tau) > lim))
            || set_float(l_torque, i, clipped) || set_float(l_sliding, i, s_th)) {
            Py_DECREF(est);
            goto fail;
        }
        int held = 0;
        if (hold != Py_None) {
            PyObject *flag = PySequence_GetItem(hold, i);
            if (flag == NULL) {
                Py_DECREF(est);
                goto fail;
            }
            held = PyObject_IsTrue(flag);
            Py_DECREF(flag);
            if (held < 0) {
                Py_DECREF(est);
                goto fail;
            }
        }
        if (!held) {
            const double eta[4] = {-psi0 * s_th, -psi1 * s_th, -w * s_th, -s_th};
            if (adapt(ad, est, e, steps, eta)) {
                Py_DECREF(est);
                goto fail;
            }
        }
        Py_DECREF(est);
        continue;
    fail:
        failed = 1;
    }
    Py_XDECREF(force_seq);
    Py_XDECREF(slip_seq);
    Py_XDECREF(angle_seq);
    Py_XDECREF(speed_seq);
    /* the state lists hold what the Python loop had written when it stopped (raised or not) */
    PyObject *type = NULL, *value = NULL, *traceback = NULL;
    if (failed) PyErr_Fetch(&type, &value, &traceback);
    int written = write_list(l_slip_f, slip_f) || write_list(l_rate, slip_rate)
                  || write_list(l_ref_w, ref_w) || write_list(l_ref_a, ref_a)
                  || write_list(l_ref_acc, ref_acc);
    if (failed) {
        if (written) PyErr_Clear();
        PyErr_Restore(type, value, traceback);
        return NULL;
    }
    if (written) return NULL;
    Py_RETURN_NONE;
}

static int all_finite(const double *x, int n) {
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* The items of a list of exactly n numbers as doubles; 0 where it is not one (no exception). */
static int read_exact(PyObject *obj, double *out, Py_ssize_t n) {
    if (!PyList_Check(obj) || PyList_GET_SIZE(obj) != n) return 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PyList_GET_ITEM(obj, i);
        if (!PyFloat_CheckExact(item)) return 0;
        out[i] = PyFloat_AS_DOUBLE(item);
    }
    return 1;
}

/* ChassisArc.step (controllers/chassis_arc.py), compiled: the same operations in the same
 * order, then the adaptation step of its ProjectedAdaptation (ProjectedAdaptation.update with
 * eta = -Y^T s). Returns ((e_x, e_y), (s_x, s_y), (u_x, u_phi), reference yaw rate), the
 * estimate and projected lists updated in place; or None, having changed nothing, where the
 * Python code must run: the error bound acts (math.hypot is Python's own), a divisor is zero
 * (Python raises, with its state as it leaves it), an input, an output or a new estimate is
 * not finite (a NaN's sign bit is Python's evaluation order's), or an input is not the lists
 * of floats the step expects.
 *
 * chassis_step(pose, velocity, ref_pos, ref_vel, ref_acc, consts, adaptation, adapt,
 *              coupling, lateral, lateral_weight)
 *     pose, velocity: lists of 3 floats; ref_*: lists of 2; consts: (L, Lambda, k_h, k_n,
 *     max_error or None, w_s, T_s); adaptation: the ProjectedAdaptation (6 parameters);
 *     lateral: None or sum Fhat_yi. */
static PyObject *py_chassis_step(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 11) {
        PyErr_Format(PyExc_TypeError, "chassis_step: need 11 arguments, got %zd", nargs);
        return NULL;
    }
    double q[3], v[3], rp[2], rv[2], ra[2], k[7], lateral = 0.0, lw;
    PyObject *consts = args[5];
    if (!read_exact(args[0], q, 3) || !read_exact(args[1], v, 3) || !read_exact(args[2], rp, 2)
        || !read_exact(args[3], rv, 2) || !read_exact(args[4], ra, 2) || !PyTuple_Check(consts)
        || PyTuple_GET_SIZE(consts) != 7)
        Py_RETURN_NONE;
    const int has_bound = PyTuple_GET_ITEM(consts, 4) != Py_None;
    for (int n = 0; n < 7; n++) {
        PyObject *item = PyTuple_GET_ITEM(consts, n);
        if (n == 4 && !has_bound) continue;
        if (!PyFloat_CheckExact(item)) Py_RETURN_NONE;
        k[n] = PyFloat_AS_DOUBLE(item);
    }
    const int has_lateral = args[9] != Py_None;
    if ((has_lateral && !PyFloat_CheckExact(args[9])) || !PyFloat_CheckExact(args[10]))
        Py_RETURN_NONE;
    if (has_lateral) lateral = PyFloat_AS_DOUBLE(args[9]);
    lw = PyFloat_AS_DOUBLE(args[10]);
    const int adapt_on = PyObject_IsTrue(args[7]), coupling = PyObject_IsTrue(args[8]);
    if (adapt_on < 0 || coupling < 0) return NULL;
    PyObject *ad = args[6], *lists[5] = {NULL, NULL, NULL, NULL, NULL};
    PyObject *names[5] = {s_estimate, s_gain, s_lower, s_upper, s_projected};
    PyObject *result = NULL;
    double th[6], g[6], lo[6], hi[6];
    for (int n = 0; n < 5; n++) {
        lists[n] = PyObject_GetAttr(ad, names[n]);
        if (lists[n] == NULL) goto done;
    }
    if (!read_exact(lists[0], th, 6) || !read_exact(lists[1], g, 6)
        || !read_exact(lists[2], lo, 6) || !read_exact(lists[3], hi, 6)
        || !PyList_Check(lists[4]) || PyList_GET_SIZE(lists[4]) != 6)
        goto python;
    /* NaN: x86 passes on the first operand's NaN where both are one, and C may swap the
     * operands of + and *; so any NaN on the way is Python's (its sign bit is Python's) */
    if (!all_finite(q, 3) || !all_finite(v, 3) || !all_finite(rp, 2) || !all_finite(rv, 2)
        || !all_finite(ra, 2) || !all_finite(th, 6) || !isfinite(lateral) || !isfinite(lw))
        goto python;
    const double L = k[0], lam = k[1], k_h = k[2], k_n = k[3], w_s = k[5], ts = k[6];
    const double x = q[0], y = q[1], phi = q[2], vx = v[0], vy = v[1], w = v[2];
    const double c = cos(phi), s = sin(phi);
    const double ozx = x + L * c, ozy = y + L * s;
    const double xd = vx * c - vy * s, yd = vx * s + vy * c;
    const double ozdx = xd - L * w * s, ozdy = yd + L * w * c;
    const double ex = ozx - rp[0], ey = ozy - rp[1];
    if (has_bound && ex * ex + ey * ey > k[4] * k[4]) goto python; /* math.hypot's scale */
    /* every divisor of the step (Python raises ZeroDivisionError at the first zero one) */
    if (L * L == 0.0 || w_s == 0.0 || L == 0.0 || (has_lateral && th[0] == 0.0)) goto python;
    const double edx = ozdx - rv[0], edy = ozdy - rv[1];
    const double sx = edx + lam * ex, sy = edy + lam * ey;
    const double rvx = rv[0] - lam * ex, rvy = rv[1] - lam * ey;
    const double rax = ra[0] - lam * edx, ray = ra[1] - lam * edy;
    const double hr1 = c * rvx + s * rvy, nr1 = -s * rvx + c * rvy;
    const double hr2 = c * rax + s * ray, nr2 = -s * rax + c * ray;
    const double hs = c * sx + s * sy, ns = -s * sx + c * sy;
    const double y_m = hr2 + w * nr1;
    const double y_j = (nr2 - w * hr1) / (L * L);
    const double y_mr = tanh(w / w_s) / L;
    double u_x = th[0] * y_m - th[2] - k_h * hs;
    double u_phi = L * (th[1] * y_j - th[4] / L + th[5] * y_mr - k_n * ns);
    if (coupling) u_x -= th[0] * w * vy;
    if (has_lateral) u_phi -= lw * (th[1] / L) * (lateral / th[0] - w * vx);
    const double yaw_ref = (nr1 - vy) / L;
    double next[6];
    int at_bound[6] = {0, 0, 0, 0, 0, 0};
    if (adapt_on) {
        const double eta[6] = {-y_m * hs, -y_j * ns, hs, 0.0, ns / L, -y_mr * ns};
        for (int i = 0; i < 6; i++) {
            next[i] = th[i];
            if (g[i] == 0.0) continue;
            double value = th[i] + ts * g[i] * eta[i];
            if (value < lo[i]) {
                value = lo[i];
                at_bound[i] = 1;
            } else if (value > hi[i]) {
                value = hi[i];
                at_bound[i] = 1;
            }
            next[i] = value;
        }
        if (!all_finite(next, 6)) goto python;
    }
    const double outputs[7] = {ex, ey, sx, sy, u_x, u_phi, yaw_ref};
    if (!all_finite(outputs, 7)) goto python; /* a NaN or an overflow on the way */
    if (adapt_on)
        for (int i = 0; i < 6; i++) {
            if (g[i] != 0.0 && set_float(lists[0], i, next[i])) goto done;
            if (PyList_SetItem(lists[4], i, Py_NewRef(at_bound[i] ? Py_True : Py_False)))
                goto done;
        }
    result = Py_BuildValue("((dd)(dd)(dd)d)", ex, ey, sx, sy, u_x, u_phi, yaw_ref);
    goto done;
python:
    result = Py_NewRef(Py_None);
done:
    for (int n = 0; n < 5; n++) Py_XDECREF(lists[n]);
    return result;
}

/* fsum(list) -> float or None: fsum_fast's value, None where it leaves it to math.fsum. */
static PyObject *py_fsum(PyObject *module, PyObject *list) {
    (void)module;
    if (!PyList_Check(list)) {
        PyErr_SetString(PyExc_TypeError, "fsum: need a list");
        return NULL;
    }
    double total;
    if (!fsum_fast(list, &total)) Py_RETURN_NONE;
    return PyFloat_FromDouble(total);
}

static PyMethodDef methods[] = {
    {"fsum", (PyCFunction)py_fsum, METH_O,
     "math.fsum of a list of finite floats, compiled; None where math.fsum must say."},
    {"chassis_step", (PyCFunction)(void (*)(void))py_chassis_step, METH_FASTCALL,
     "ChassisArc.step and its adaptation step, compiled; None where Python must run it."},
    {"step", (PyCFunction)(void (*)(void))py_step, METH_FASTCALL,
     "BeltArc.step's loop over the wheels, compiled (see the source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_belt_native",
    "BeltArc.step's loop over the four wheels, compiled (ssmr_mj.controllers.belt_arc).",
    -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__belt_native(void) {
    s_estimate = PyUnicode_InternFromString("estimate");
    s_gain = PyUnicode_InternFromString("gain");
    s_lower = PyUnicode_InternFromString("lower");
    s_upper = PyUnicode_InternFromString("upper");
    s_projected = PyUnicode_InternFromString("projected");
    if (!s_estimate || !s_gain || !s_lower || !s_upper || !s_projected) return NULL;
    return PyModule_Create(&module_def);
}
