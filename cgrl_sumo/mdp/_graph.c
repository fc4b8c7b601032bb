/* The observation graph of cgrl_sumo.mdp.graph.build_graph, compiled: the same arithmetic in
 * the same order, so the same bits (tests/test_graph_compiled.py holds it to the numpy
 * builder). On a scene of three vehicles the numpy builder is about eighty ufunc calls of a
 * microsecond each around a few dozen flops; this is one call.
 *
 * It covers the paper's columns [presence, x, y, vx, vy, cos_h, sin_h] in either frame,
 * graph.map_features and graph.accelerations, and the paper and radius rules; graph.py keeps
 * the other options (intentions, approach, the conflict rule) on the numpy builder.
 *
 * Built with -ffp-contract=off: a * b + c stays two roundings, as numpy's ufuncs do it.
 * cos, sin and hypot are the C library's, which numpy's float64 ufuncs call too. */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

/* params, in the order graph.py's CompiledGraph packs them */
enum {
    P_ROWS, P_COLUMNS, P_EGO_FRAME, P_RADIUS_RULE, P_DX, P_DY, P_RADIUS,
    P_X_LOW, P_X_HIGH, P_Y_LOW, P_Y_HIGH, P_V_LOW, P_V_HIGH,
    P_MAP, P_CONFLICT_SCALE, P_STOP_LINE, P_ACCEL, P_ACCEL_SCALE, P_COUNT
};

/* np.minimum(np.maximum(v, low), high): NaN passes through */
static inline double clip(double v, double low, double high) {
    const double m = v < low ? low : v;
    return m > high ? high : m;
}

/* A buffer of the given item kind ('d' float64, 'f' float32, 'q' int64), one-dimensional,
 * strided where ``strided`` (the Vehicles' columns may be views), else contiguous. */
static int get(PyObject *object, Py_buffer *view, int writable, int strided, char kind, const char *name) {
    const int flags = (writable ? PyBUF_WRITABLE : 0) | PyBUF_FORMAT | (strided ? PyBUF_STRIDES : PyBUF_C_CONTIGUOUS);
    if (PyObject_GetBuffer(object, view, flags) < 0) return -1;
    const char *format = view->format ? view->format : "B";
    if (*format == '<' || *format == '=' || *format == '@') format++;
    const char actual = (*format == 'l' && view->itemsize == 8) ? 'q' : *format;
    if (actual != kind || format[1] != '\0' || (strided && view->ndim != 1)) {
        PyErr_Format(PyExc_TypeError, "_graph.build: %s must be a%s array of %s", name, strided ? " one-dimensional" : "",
                     kind == 'd' ? "float64" : kind == 'f' ? "float32" : "int64");
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

#define AT(view, i) (*(const double *)((const char *)(view).buf + (i) * (view).strides[0]))

/* build(x, y, vx, vy, heading, accel, path, params, features, adjacency, rows) -> n
 *   x ... heading, accel: float64 (V,) of the Vehicles (accel may be empty)
 *   path: float64 [start (S, 2), segments (S, 2), lengths (S,), arc (S + 1,)] of the ego's path
 *   params: float64 (P_COUNT,)
 *   features: float32 (N, F), adjacency: float32 (N, N), both zero; rows: int64 (N,)
 * Fills features, adjacency and rows[:n], returns n. */
static PyObject *build(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "_graph.build takes 11 arguments");
        return NULL;
    }
    static const char *names[11] = {"x", "y", "vx", "vy", "heading", "accel", "path", "params", "features", "adjacency", "rows"};
    static const char kinds[11] = {'d', 'd', 'd', 'd', 'd', 'd', 'd', 'd', 'f', 'f', 'q'};
    Py_buffer views[11];
    int got = 0;
    for (; got < 11; got++)
        if (get(args[got], &views[got], got >= 8, got < 6, kinds[got], names[got]) < 0) break;
    PyObject *result = NULL;
    if (got < 11) goto done;

    const Py_buffer vx = views[2], vy = views[3], heading = views[4], acc = views[5];
    const Py_buffer x = views[0], y = views[1];
    const double *path = views[6].buf, *p = views[7].buf;
    float *features = views[8].buf, *adjacency = views[9].buf;
    int64_t *rows = views[10].buf;
    const Py_ssize_t V = views[0].shape[0], N = (Py_ssize_t)p[P_ROWS], F = (Py_ssize_t)p[P_COLUMNS];
    const Py_ssize_t S = (views[6].len / 8 - 1) / 6;
    if (views[7].len / 8 != P_COUNT || V < 1 || N < 1 || views[8].len != N * F * 4 || views[9].len != N * N * 4
        || views[10].len != N * 8 || y.shape[0] != V || vx.shape[0] != V || vy.shape[0] != V || heading.shape[0] != V
        || (p[P_ACCEL] != 0.0 && acc.shape[0] != V) || (p[P_MAP] != 0.0 && S < 1)) {
        PyErr_SetString(PyExc_ValueError, "_graph.build: arrays of inconsistent sizes");
        goto done;
    }

    double *scratch = PyMem_Malloc(3 * N * sizeof(double));
    if (scratch == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double *near = scratch, *cos_h = scratch + N, *sin_h = scratch + 2 * N;

    /* rows: the ego, then the nearest N - 1 by distance (np.argsort kind="stable") */
    Py_ssize_t n = 1;
    rows[0] = 0;
    for (Py_ssize_t i = 1; i < V && N > 1; i++) {
        double d = hypot(AT(x, i) - AT(x, 0), AT(y, i) - AT(y, 0));
        Py_ssize_t j = n - 1;
        if (n == N) {  /* full: enters only if nearer than the farthest kept */
            if (!(d < near[N - 2])) continue;
            j = N - 2;
        } else {
            n++;
        }
        while (j > 0 && near[j - 1] > d) {  /* ties keep their order */
            near[j] = near[j - 1];
            rows[j + 1] = rows[j];
            j--;
        }
        near[j] = d;
        rows[j + 1] = i;
    }

    /* the kinematic columns */
    const double low[4] = {p[P_X_LOW], p[P_Y_LOW], p[P_V_LOW], p[P_V_LOW]};
    const double width[4] = {p[P_X_HIGH] - p[P_X_LOW], p[P_Y_HIGH] - p[P_Y_LOW], p[P_V_HIGH] - p[P_V_LOW], p[P_V_HIGH] - p[P_V_LOW]};
    for (Py_ssize_t r = 0; r < n; r++) {
        const int64_t i = rows[r];
        const double value[4] = {AT(x, i), AT(y, i), AT(vx, i), AT(vy, i)}, ego[4] = {AT(x, 0), AT(y, 0), AT(vx, 0), AT(vy, 0)};
        float *row = features + r * F;
        row[0] = 1.0f;
        for (int k = 0; k < 4; k++) {
            if (p[P_EGO_FRAME] != 0.0 && r > 0)  /* _scale_offset of the offset from the ego */
                row[1 + k] = (float)clip(2.0 * (value[k] - ego[k]) / width[k], -1.0, 1.0);
            else  /* _scale */
                row[1 + k] = (float)clip(2.0 * (value[k] - low[k]) / width[k] - 1.0, -1.0, 1.0);
        }
        cos_h[r] = cos(AT(heading, i));
        sin_h[r] = sin(AT(heading, i));
        row[5] = (float)cos_h[r];
        row[6] = (float)sin_h[r];
    }
    Py_ssize_t column = 7;

    if (p[P_MAP] != 0.0) {  /* _map_features: [crosses, to_conflict, ego_to_conflict] */
        const double *start = path, *segment = path + 2 * S, *length = path + 4 * S, *arc = path + 5 * S;
        const double scale = p[P_CONFLICT_SCALE];
        /* EgoPath.project of the ego: the nearest foot on the path */
        const double x0 = AT(x, 0), y0 = AT(y, 0);
        double best = 0.0, ego_arc = 0.0;
        for (Py_ssize_t k = 0; k < S; k++) {
            const double dx = segment[2 * k], dy = segment[2 * k + 1];
            const double along = clip(((x0 - start[2 * k]) * dx + (y0 - start[2 * k + 1]) * dy) / (length[k] * length[k]), 0.0, 1.0);
            const double gap = hypot(start[2 * k] + along * dx - x0, start[2 * k + 1] + along * dy - y0);
            if (k == 0 || gap < best) {
                best = gap;
                ego_arc = arc[k] + along * length[k];
            }
        }
        features[column + 1] = (float)clip((p[P_STOP_LINE] - ego_arc) / scale, -1.0, 1.0);
        /* EgoPath.crossings of the others: where each heading line first crosses the path */
        for (Py_ssize_t r = 1; r < n; r++) {
            const int64_t i = rows[r];
            const double ux = cos_h[r], uy = sin_h[r];
            double distance = INFINITY, where = 0.0;
            for (Py_ssize_t k = 0; k < S; k++) {
                const double dx = segment[2 * k], dy = segment[2 * k + 1];
                const double ax = start[2 * k] - AT(x, i), ay = start[2 * k + 1] - AT(y, i);
                const double denom = ux * dy - uy * dx;
                const double t = (ax * dy - ay * dx) / denom, s = (ax * uy - ay * ux) / denom;
                if (fabs(denom) > 1e-9 && t >= 0 && s >= 0 && s <= 1 && t < distance) {
                    distance = t;
                    where = arc[k] + s * length[k];
                }
            }
            float *row = features + r * F + column;
            if (isfinite(distance) && distance < 2.0 * scale) {
                row[0] = 1.0f;
                row[1] = (float)clip(distance / scale, -1.0, 1.0);
                row[2] = (float)clip((where - ego_arc) / scale, -1.0, 1.0);
            }
        }
        column += 3;
    }

    if (p[P_ACCEL] != 0.0) {
        for (Py_ssize_t r = 0; r < n; r++)
            features[r * F + column] = (float)clip(AT(acc, rows[r]) / p[P_ACCEL_SCALE], -1.0, 1.0);
        column += 1;
    }

    /* _edges: the paper's box (|dx| < dx and |dy| < dy) or the radius rule, no self-loops */
    for (Py_ssize_t a = 0; a < n; a++) {
        for (Py_ssize_t b = 0; b < n; b++) {
            if (a == b) continue;
            const double ddx = AT(x, rows[a]) - AT(x, rows[b]), ddy = AT(y, rows[a]) - AT(y, rows[b]);
            const int close = p[P_RADIUS_RULE] != 0.0 ? hypot(ddx, ddy) < p[P_RADIUS] : (fabs(ddx) < p[P_DX] && fabs(ddy) < p[P_DY]);
            adjacency[a * N + b] = close ? 1.0f : 0.0f;
        }
    }
    PyMem_Free(scratch);
    result = PyLong_FromSsize_t(n);

done:
    for (int k = 0; k < got; k++) PyBuffer_Release(&views[k]);
    return result;
}

static PyMethodDef methods[] = {
    {"build", (PyCFunction)(void (*)(void))build, METH_FASTCALL, "The observation graph (see cgrl_sumo.mdp.graph.CompiledGraph)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, .m_name = "_graph", .m_doc = "The compiled observation graph.", .m_size = -1, .m_methods = methods,
};

PyMODINIT_FUNC PyInit__graph(void) { return PyModule_Create(&module); }
