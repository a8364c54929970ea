/* Compiled hot paths of the core controller (optional; bsc_qp/_compiled.py is the Python side).
 *
 * As bsc_qp/sim/_kernels.c: each function is the numpy reference next to its caller, with the same IEEE
 * operations per element in the same order (built with -ffp-contract=off, no fast-math), so the results are bit
 * for bit the reference's; transcendental functions stay in numpy (the caller passes their values in).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#ifndef M_PI /* math.h defines it under _GNU_SOURCE (pyconfig.h sets it on Linux); not ISO C */
#define M_PI 3.14159265358979323846
#endif

/* ------------------------------------------------------------------------------------------- helpers */

/* One array argument: C-contiguous (else the exporter's error, a ValueError from numpy), `n` items of 8 bytes
 * (else a ValueError naming it; n < 0: any length); None is accepted (buf->obj stays NULL) when `optional`.
 * Returns 0 on error with the exception set. */
static int get8(PyObject *obj, Py_buffer *buf, Py_ssize_t n, int writable, int optional, const char *name) {
    if (optional && obj == Py_None) return 1;
    if (PyObject_GetBuffer(obj, buf, writable ? PyBUF_WRITABLE : PyBUF_SIMPLE) < 0) return 0;
    if (n >= 0 && buf->len != n * 8) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of 8 bytes, got %zd bytes", name, n, buf->len);
        return 0;
    }
    return 1;
}

/* As get8 for an output buffer that may be longer than the `n` items written. */
static int get8_room(PyObject *obj, Py_buffer *buf, Py_ssize_t n, int optional, const char *name) {
    if (!get8(obj, buf, -1, 1, optional, name)) return 0;
    if (buf->obj != NULL && buf->len < n * 8) {
        PyErr_Format(PyExc_ValueError, "%s: room for %zd items of 8 bytes needed, got %zd bytes", name, n, buf->len);
        return 0;
    }
    return 1;
}

static void release(Py_buffer *bufs, int n) {
    for (int i = 0; i < n; i++)
        if (bufs[i].obj != NULL) PyBuffer_Release(&bufs[i]);
}

/* ------------------------------------------------------------------------------------------- sector choice */

static const char barrier_select_doc[] =
    "barrier_select(chosen, ang, dist, m, reach) -> k\n\n"
    "ObstacleBarrier.select's sector choice (bit for bit): with sector = min(int((ang + pi) * m / (2 pi)), m - 1)\n"
    "and key = sector * (reach + 1) + dist, the index of the least key in each non-empty sector (the first of\n"
    "equal keys, as numpy's stable argsort), sectors ascending, into the first k entries of chosen (int64, m).\n"
    "ang (n,) bearings [rad] from numpy's arctan2, dist (n,) [m], every dist <= reach. Returns -1 (nothing\n"
    "written) when a bearing is not finite: the caller runs the numpy path then.";

static PyObject *barrier_select(PyObject *self, PyObject *args) {
    PyObject *o[3];
    Py_ssize_t m;
    double reach;
    if (!PyArg_ParseTuple(args, "OOOnd", &o[0], &o[1], &o[2], &m, &reach)) return NULL;
    Py_buffer bf[3];
    memset(bf, 0, sizeof(bf));
    PyObject *res = NULL;
    int64_t *best = NULL;
    for (int i = 0; i < 3; i++)
        if (!get8(o[i], &bf[i], -1, i == 0, 0, "barrier_select")) goto done;
    Py_ssize_t n = bf[1].len / 8;
    if (m < 1) {
        PyErr_Format(PyExc_ValueError, "barrier_select: m=%zd must be >= 1", m);
        goto done;
    }
    if (bf[0].len != m * 8 || bf[1].len != n * 8 || bf[2].len != n * 8) {
        PyErr_Format(PyExc_ValueError, "barrier_select: expected chosen (%zd,) int64, ang and dist (%zd,) float64",
                     m, n);
        goto done;
    }
    const double *ang = bf[1].buf, *d = bf[2].buf;
    int64_t *chosen = bf[0].buf;
    for (Py_ssize_t i = 0; i < n; i++)
        if (!isfinite(ang[i])) {
            res = PyLong_FromLong(-1);
            goto done;
        }
    best = PyMem_Malloc(sizeof(int64_t) * (size_t)m);
    double *best_key = PyMem_Malloc(sizeof(double) * (size_t)m);
    if (best == NULL || best_key == NULL) {
        PyMem_Free(best_key);
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t s = 0; s < m; s++) best[s] = -1;
    const double scale = (double)m / (2.0 * M_PI), step = reach + 1.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        int64_t s = (int64_t)((ang[i] + M_PI) * scale); /* astype(int64): toward zero; the value is >= 0 */
        if (s > m - 1) s = m - 1;
        const double key = (double)s * step + d[i];
        /* the least key; equal keys keep the first index (a stable sort's first); NaN keys never win, as
         * numpy sorts them last */
        if (best[s] < 0 || key < best_key[s] || (best_key[s] != best_key[s] && key == key)) {
            best[s] = i;
            best_key[s] = key;
        }
    }
    Py_ssize_t k = 0;
    for (Py_ssize_t s = 0; s < m; s++)
        if (best[s] >= 0) chosen[k++] = best[s];
    PyMem_Free(best_key);
    res = PyLong_FromSsize_t(k);
done:
    PyMem_Free(best);
    release(bf, 3);
    return res;
}

/* ------------------------------------------------------------------------------------------- input check */

static const char points_dist_doc[] =
    "points_dist(dist, pts, vel, vmax) -> (dmin, dmax, vel_ok)\n\n"
    "check_inputs' obstacle distances (bit for bit): dist (n,) float64 gets sqrt(x * x + y * y) of each row of\n"
    "pts (n, 2) float64 [m]; dmin, dmax are its extremes, NaN when a distance is NaN (numpy's min and max);\n"
    "vel_ok is False when an entry of vel (n, 2) [m/s], or None, is NaN or beyond +-vmax.";

static PyObject *points_dist(PyObject *self, PyObject *args) {
    PyObject *o[3];
    double vmax;
    if (!PyArg_ParseTuple(args, "OOOd", &o[0], &o[1], &o[2], &vmax)) return NULL;
    Py_buffer bf[3];
    memset(bf, 0, sizeof(bf));
    PyObject *res = NULL;
    if (!get8(o[0], &bf[0], -1, 1, 0, "dist")) goto done;
    Py_ssize_t n = bf[0].len / 8;
    if (n < 1) {
        PyErr_SetString(PyExc_ValueError, "points_dist: needs at least one point");
        goto done;
    }
    if (!get8(o[1], &bf[1], 2 * n, 0, 0, "pts") || !get8(o[2], &bf[2], 2 * n, 0, 1, "vel")) goto done;
    double *d = bf[0].buf;
    const double *p = bf[1].buf;
    double dmin = INFINITY, dmax = -INFINITY;
    int nan = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        const double x = p[2 * i], y = p[2 * i + 1];
        const double di = sqrt(x * x + y * y);
        d[i] = di;
        if (di != di) nan = 1;
        if (di < dmin) dmin = di;
        if (di > dmax) dmax = di;
    }
    if (nan) dmin = dmax = NAN;
    int vel_ok = 1;
    if (bf[2].obj != NULL) {
        const double *v = bf[2].buf;
        for (Py_ssize_t i = 0; i < 2 * n; i++)
            if (!(v[i] >= -vmax && v[i] <= vmax)) { /* NaN fails too */
                vel_ok = 0;
                break;
            }
    }
    res = Py_BuildValue("ddO", dmin, dmax, vel_ok ? Py_True : Py_False);
done:
    release(bf, 3);
    return res;
}

/* ------------------------------------------------------------------------------------------- barrier rows */

static const char barrier_gather_doc[] =
    "barrier_gather(idx, p_out, d_out, v_out, pts, dist, vel, reach) -> n\n\n"
    "ObstacleBarrier.select's range filter: the points with 1e-9 < dist <= reach [m], in input order - their\n"
    "indices into idx (int64, capacity N), their rows of pts (N, 2) into p_out, of dist (N,) into d_out and of\n"
    "vel (N, 2) into v_out (vel and v_out None for static points); every output has room for N entries or rows.";

static PyObject *barrier_gather(PyObject *self, PyObject *args) {
    PyObject *o[7];
    double reach;
    if (!PyArg_ParseTuple(args, "OOOOOOOd", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &reach)) return NULL;
    Py_buffer bf[7];
    memset(bf, 0, sizeof(bf));
    PyObject *res = NULL;
    if (!get8(o[5], &bf[5], -1, 0, 0, "dist")) goto done;
    Py_ssize_t n = bf[5].len / 8;
    if (!get8_room(o[0], &bf[0], n, 0, "idx") || !get8_room(o[1], &bf[1], 2 * n, 0, "p_out") ||
        !get8_room(o[2], &bf[2], n, 0, "d_out") || !get8_room(o[3], &bf[3], 2 * n, 1, "v_out") ||
        !get8(o[4], &bf[4], 2 * n, 0, 0, "pts") || !get8(o[6], &bf[6], 2 * n, 0, 1, "vel"))
        goto done;
    if ((bf[3].obj == NULL) != (bf[6].obj == NULL)) {
        PyErr_SetString(PyExc_ValueError, "barrier_gather: give both vel and v_out, or neither");
        goto done;
    }
    int64_t *idx = bf[0].buf;
    double *po = bf[1].buf, *dout = bf[2].buf, *vo = bf[3].buf;
    const double *p = bf[4].buf, *d = bf[5].buf, *v = bf[6].buf;
    Py_ssize_t k = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (!(d[i] > 1e-9 && d[i] <= reach)) continue; /* (dist > 1e-9) & (dist <= reach) */
        idx[k] = i;
        po[2 * k] = p[2 * i];
        po[2 * k + 1] = p[2 * i + 1];
        dout[k] = d[i];
        if (v != NULL) {
            vo[2 * k] = v[2 * i];
            vo[2 * k + 1] = v[2 * i + 1];
        }
        k++;
    }
    res = PyLong_FromSsize_t(k);
done:
    release(bf, 7);
    return res;
}

static const char barrier_rows_doc[] =
    "barrier_rows(G, h, normals, R, points, pts, dist, vel, sel, k, rs, gdt, c, s)\n\n"
    "ObstacleBarrier.fill's rows but the heading's rotation (bit for bit): G (m + 1, 4) and h (m + 1,) the\n"
    "barrier's rows; for j < k the point i = sel[j] (sel int64, or None: i = j) of pts (n, 2), dist (n,) and vel\n"
    "(n, 2) or None gives normals[j] = pts[i] * (1 / dist[i]) (normals (m, 2)), points[j] = pts[i] (points (k, 2)\n"
    "or None), G[j, 2:] = (0, -1), h[j] = (dist[i] - rs) * gdt (+ (0 + n_x v_x) + n_y v_y, numpy's row sum); rows\n"
    "k..m-1 are 0 x <= 1 and row m is -s <= 0. R (2, 2) gets [[c, s], [-s, c]]; G[j, :2] for j < k is left to\n"
    "the caller (normals @ R: a matmul, which BLAS may fuse).";

static PyObject *barrier_rows(PyObject *self, PyObject *args) {
    PyObject *o[9];
    Py_ssize_t k;
    double rs, gdt, c, s;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOndddd", &o[0], &o[1], &o[2], &o[8], &o[3], &o[4], &o[5], &o[6], &o[7],
                          &k, &rs, &gdt, &c, &s))
        return NULL;
    Py_buffer bf[9];
    memset(bf, 0, sizeof(bf));
    PyObject *res = NULL;
    if (!get8(o[1], &bf[1], -1, 1, 0, "h")) goto done;
    const Py_ssize_t m = bf[1].len / 8 - 1;
    if (m < 1 || k < 0 || k > m) {
        PyErr_Format(PyExc_ValueError, "barrier_rows: k=%zd rows of m=%zd (h holds m + 1)", k, m);
        goto done;
    }
    if (!get8(o[0], &bf[0], 4 * (m + 1), 1, 0, "G") || !get8(o[2], &bf[2], 2 * m, 1, 0, "normals") ||
        !get8(o[3], &bf[3], 2 * k, 1, 1, "points") || !get8(o[5], &bf[5], -1, 0, 0, "dist") ||
        !get8(o[8], &bf[8], 4, 1, 0, "R"))
        goto done;
    const Py_ssize_t n = bf[5].len / 8;
    if (!get8(o[4], &bf[4], 2 * n, 0, 0, "pts") || !get8(o[6], &bf[6], 2 * n, 0, 1, "vel") ||
        !get8(o[7], &bf[7], k, 0, 1, "sel"))
        goto done;
    const int64_t *sel = bf[7].buf;
    if (sel == NULL && k > n) {
        PyErr_Format(PyExc_ValueError, "barrier_rows: k=%zd rows from %zd points", k, n);
        goto done;
    }
    for (Py_ssize_t j = 0; sel != NULL && j < k; j++)
        if (sel[j] < 0 || sel[j] >= n) {
            PyErr_Format(PyExc_ValueError, "barrier_rows: sel[%zd]=%lld is not a point of %zd", j,
                         (long long)sel[j], n);
            goto done;
        }
    double *G = bf[0].buf, *h = bf[1].buf, *nrm = bf[2].buf, *pout = bf[3].buf;
    const double *p = bf[4].buf, *d = bf[5].buf, *v = bf[6].buf;
    for (Py_ssize_t j = 0; j < k; j++) {
        const Py_ssize_t i = sel != NULL ? (Py_ssize_t)sel[j] : j;
        const double px = p[2 * i], py = p[2 * i + 1], inv = 1.0 / d[i];
        const double nx = px * inv, ny = py * inv;
        nrm[2 * j] = nx;
        nrm[2 * j + 1] = ny;
        if (pout != NULL) {
            pout[2 * j] = px;
            pout[2 * j + 1] = py;
        }
        G[4 * j + 2] = 0.0;
        G[4 * j + 3] = -1.0;
        double hj = (d[i] - rs) * gdt;
        if (v != NULL) hj += (0.0 + nx * v[2 * i]) + ny * v[2 * i + 1]; /* numpy's sum of a row of two */
        h[j] = hj;
    }
    for (Py_ssize_t j = k; j < m; j++) {
        G[4 * j] = G[4 * j + 1] = G[4 * j + 2] = G[4 * j + 3] = 0.0;
        h[j] = 1.0;
    }
    G[4 * m] = G[4 * m + 1] = G[4 * m + 2] = 0.0;
    G[4 * m + 3] = -1.0;
    h[m] = 0.0;
    double *R = bf[8].buf;
    R[0] = c;
    R[1] = s;
    R[2] = -s;
    R[3] = c;
    Py_INCREF(Py_None);
    res = Py_None;
done:
    release(bf, 9);
    return res;
}

/* ------------------------------------------------------------------------------------------- actuator rows */

static const char actuator_columns_doc[] =
    "actuator_columns(G, g_v, c, s)\n\n"
    "ActuatorRows' differential-drive fill (bit for bit): G[i, 0] = g_v[i] * c and G[i, 1] = g_v[i] * s for the\n"
    "rows of G (r, 4); c, s the heading's cosine and sine.";

static PyObject *actuator_columns(PyObject *self, PyObject *args) {
    PyObject *o[2];
    double c, s;
    if (!PyArg_ParseTuple(args, "OOdd", &o[0], &o[1], &c, &s)) return NULL;
    Py_buffer bf[2];
    memset(bf, 0, sizeof(bf));
    PyObject *res = NULL;
    if (!get8(o[1], &bf[1], -1, 0, 0, "g_v")) goto done;
    const Py_ssize_t r = bf[1].len / 8;
    if (!get8(o[0], &bf[0], 4 * r, 1, 0, "G")) goto done;
    double *G = bf[0].buf;
    const double *g = bf[1].buf;
    for (Py_ssize_t i = 0; i < r; i++) {
        G[4 * i] = g[i] * c;
        G[4 * i + 1] = g[i] * s;
    }
    Py_INCREF(Py_None);
    res = Py_None;
done:
    release(bf, 2);
    return res;
}

/* ------------------------------------------------------------------------------------------- post-check */

static const char row_checks_doc[] =
    "row_checks(G, h, x, skip, active_tol, break_tol) -> (broken, active) or None\n\n"
    "The post-check's decisions on the gaps g = h - G x of the answer x (4,) to the rows G (r, 4) <= h (r,):\n"
    "broken is whether some g < break_tol, active the indices i != skip with g <= active_tol, ascending.\n"
    "numpy computes g with BLAS (any order, fused or not); this kernel computes it left to right. Two such\n"
    "evaluations of h_i - sum_j G_ij x_j differ by at most 2 gamma_5 S_i, S_i = |h_i| + sum_j |G_ij x_j|\n"
    "(gamma_5 = 5u / (1 - 5u), u = 2^-53: the rounding bound of any evaluation order, Higham, Accuracy and\n"
    "Stability of Numerical Algorithms, 2nd ed., sec. 3.1), about 10 u S_i. A gap within 64 u S_i of a threshold\n"
    "could fall on the other side in numpy: the kernel returns None then, and the caller computes numpy's gaps.\n"
    "Otherwise both decisions are numpy's. NaN anywhere: None.";

static PyObject *row_checks(PyObject *self, PyObject *args) {
    PyObject *o[3];
    Py_ssize_t skip;
    double active_tol, break_tol;
    if (!PyArg_ParseTuple(args, "OOOndd", &o[0], &o[1], &o[2], &skip, &active_tol, &break_tol)) return NULL;
    Py_buffer bf[3];
    memset(bf, 0, sizeof(bf));
    PyObject *res = NULL, *active = NULL;
    if (!get8(o[1], &bf[1], -1, 0, 0, "h")) goto done;
    const Py_ssize_t r = bf[1].len / 8;
    if (!get8(o[0], &bf[0], 4 * r, 0, 0, "G") || !get8(o[2], &bf[2], 4, 0, 0, "x")) goto done;
    const double *G = bf[0].buf, *h = bf[1].buf, *x = bf[2].buf;
    const double margin = 64.0 * 0x1p-53; /* 64 u: over 6 x 2 gamma_5 */
    int broken = 0;
    Py_ssize_t n_active = 0;
    int64_t idx_small[64];
    int64_t *idx = r <= 64 ? idx_small : PyMem_Malloc(sizeof(int64_t) * (size_t)r);
    if (idx == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t i = 0; i < r; i++) {
        const double *g = G + 4 * i;
        const double p0 = g[0] * x[0], p1 = g[1] * x[1], p2 = g[2] * x[2], p3 = g[3] * x[3];
        const double gap = h[i] - (((p0 + p1) + p2) + p3);
        const double tau = margin * (fabs(h[i]) + fabs(p0) + fabs(p1) + fabs(p2) + fabs(p3));
        if (!(fabs(gap - break_tol) > tau && fabs(gap - active_tol) > tau)) { /* near a threshold, or NaN */
            if (idx != idx_small) PyMem_Free(idx);
            Py_INCREF(Py_None);
            res = Py_None;
            goto done;
        }
        if (gap < break_tol) broken = 1;
        if (gap <= active_tol && i != skip) idx[n_active++] = i;
    }
    active = PyTuple_New(n_active);
    for (Py_ssize_t k = 0; active != NULL && k < n_active; k++) {
        PyObject *v = PyLong_FromLongLong((long long)idx[k]);
        if (v == NULL) {
            Py_CLEAR(active);
            break;
        }
        PyTuple_SET_ITEM(active, k, v);
    }
    if (idx != idx_small) PyMem_Free(idx);
    if (active != NULL) res = Py_BuildValue("ON", broken ? Py_True : Py_False, active);
done:
    release(bf, 3);
    return res;
}

static PyMethodDef methods[] = {
    {"barrier_select", barrier_select, METH_VARARGS, barrier_select_doc},
    {"points_dist", points_dist, METH_VARARGS, points_dist_doc},
    {"barrier_gather", barrier_gather, METH_VARARGS, barrier_gather_doc},
    {"barrier_rows", barrier_rows, METH_VARARGS, barrier_rows_doc},
    {"actuator_columns", actuator_columns, METH_VARARGS, actuator_columns_doc},
    {"row_checks", row_checks, METH_VARARGS, row_checks_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_core_kernels",
    "Compiled hot paths of the bsc_qp core (bit for bit the numpy references; see bsc_qp/_compiled.py).",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__core_kernels(void) { return PyModule_Create(&module); }
