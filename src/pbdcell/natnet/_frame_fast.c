/* Compiled NAT_FRAMEOFDATA decoder: the same plain dicts and lists as
 * frame_decode.decode_frame_pure, built straight from the bytes.
 *
 * Contract with frame_decode.py: decode_frame(data, off, end, flags) returns the frame
 * dict, or None on ANY irregularity (truncation, bad count, non-zero end tag, leftover
 * bytes, 4.1+ byte counts that disagree with the records, ...). None sets no exception:
 * the caller then runs the pure-Python decoder, which raises the NatNetError (or keeps
 * `section_sizes`), so error messages and odd cases live in one place. An exception
 * (MemoryError) is raised only when the C API itself fails.
 *
 * The version table stays in versions.Layout: frame_decode.py turns a Layout into the
 * flag bits below (exported as module constants so both sides agree by name).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

enum {
    RIGID_BODY_MARKERS = 1 << 0,      /* < 3.0: marker block inside each rigid body */
    RIGID_BODY_PARAMS = 1 << 1,       /* >= 2.6 */
    LABELED_MARKER_PARAMS = 1 << 2,   /* >= 2.6 */
    LABELED_MARKER_RESIDUAL = 1 << 3, /* >= 3.0 */
    FORCE_PLATES = 1 << 4,            /* >= 2.9 */
    DEVICES = 1 << 5,                 /* >= 2.11 */
    ASSETS = 1 << 6,                  /* >= 4.1 */
    SECTION_SIZES = 1 << 7,           /* >= 4.1 */
    LATENCY = 1 << 8,                 /* < 3.0 */
    TIMESTAMP_F32 = 1 << 9,           /* 2.6 */
    TIMESTAMP_F64 = 1 << 10,          /* >= 2.7 */
    CAMERA_TIMESTAMPS = 1 << 11,      /* >= 3.0 */
    PRECISION_TIMESTAMP = 1 << 12,    /* >= 4.1 */
    FRAME_PARAMS = 1 << 13,           /* >= 2.6 */
};

/* ------------------------------------------------------------------ interned keys */

/* Created once at import: PyDict_SetItem with an interned str reuses its cached hash. */
#define KEYS(X) \
    X(message) X(frame) X(marker_sets) X(unlabeled_markers) X(rigid_bodies) X(skeletons) \
    X(assets) X(labeled_markers) X(force_plates) X(devices) X(latency) X(timecode) \
    X(timecode_subframe) X(timestamp) X(camera_mid_exposure) X(camera_data_received) \
    X(transmit_timestamp) X(precision_timestamp_secs) X(precision_timestamp_fraction) \
    X(params) X(recording) X(tracked_models_changed) X(name) X(markers) X(id) X(position) \
    X(orientation) X(mean_error) X(tracking_valid) X(marker_ids) X(marker_sizes) \
    X(model_id) X(marker_id) X(size) X(residual) X(channels)

#define DECLARE_KEY(k) static PyObject *KEY_##k;
KEYS(DECLARE_KEY)
#undef DECLARE_KEY
static PyObject *FRAMEOFDATA_TEXT;

/* Dicts of six keys or more start as a copy of a template holding every key (values None):
 * the copy gets a table of the right size at once, where inserting key by key into a new
 * dict resizes it on the way. Filling the copy keeps the template's (the pure decoder's)
 * key order. */
static PyObject *RIGID_BODY_TEMPLATE, *ASSET_RIGID_BODY_TEMPLATE, *MARKER_TEMPLATE, *FRAME_TEMPLATE;

/* ------------------------------------------------------------------ little-endian reads */

/* Assembled byte by byte: correct on any host, and gcc turns each into one load on x86. */
static inline uint32_t u32_at(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static inline int32_t i32_at(const unsigned char *p)
{
    uint32_t u = u32_at(p);
    int32_t v;
    memcpy(&v, &u, 4);
    return v;
}

static inline uint16_t u16_at(const unsigned char *p)
{
    return (uint16_t)(p[0] | p[1] << 8);
}

static inline uint64_t u64_at(const unsigned char *p)
{
    return (uint64_t)u32_at(p) | (uint64_t)u32_at(p + 4) << 32;
}

static inline double f32_at(const unsigned char *p)
{
    uint32_t u = u32_at(p);
    float f;
    memcpy(&f, &u, 4);
    return (double)f;
}

static inline double f64_at(const unsigned char *p)
{
    uint64_t u = u64_at(p);
    double d;
    memcpy(&d, &u, 8);
    return d;
}

/* ------------------------------------------------------------------ object helpers */

typedef struct {
    const unsigned char *base; /* start of the bytes object */
    Py_ssize_t pos;            /* next byte to read */
    Py_ssize_t end;            /* one past the payload */
} Reader;

static inline Py_ssize_t left(const Reader *r) { return r->end - r->pos; }

/* A count is refused when negative or when `count` items of `item_size` bytes cannot fit
 * in what remains: checked before any list of that length is allocated. */
static inline int count_fits(const Reader *r, int32_t count, Py_ssize_t item_size)
{
    return count >= 0 && (int64_t)count * item_size <= (int64_t)left(r);
}

/* Sets d[key] = value and drops our reference to value; value NULL means a failed
 * constructor, so the exception it set is passed on. */
static inline int set_steal(PyObject *d, PyObject *key, PyObject *value)
{
    if (value == NULL)
        return -1;
    int rc = PyDict_SetItem(d, key, value);
    Py_DECREF(value);
    return rc;
}

static inline PyObject *new_bool(int truth)
{
    return Py_NewRef(truth ? Py_True : Py_False);
}

static PyObject *float_list(const unsigned char *p, Py_ssize_t n)
{
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *x = PyFloat_FromDouble(f32_at(p + 4 * i));
        if (x == NULL) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, i, x);
    }
    return list;
}

static PyObject *int_list(const unsigned char *p, Py_ssize_t n)
{
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *x = PyLong_FromLong(i32_at(p + 4 * i));
        if (x == NULL) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, i, x);
    }
    return list;
}

/* n [x, y, z] lists of float32 at p. */
static PyObject *vec3_list(const unsigned char *p, Py_ssize_t n)
{
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *xyz = float_list(p + 12 * i, 3);
        if (xyz == NULL) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, i, xyz);
    }
    return list;
}

/* Python's id >> 16 floors; C's >> on a negative int is implementation-defined. */
static inline long model_id_of(int32_t id)
{
    return (long)(((int64_t)id - (id & 0xFFFF)) / 65536);
}

/* ------------------------------------------------------------------ records */

/* The keys shared by frame, skeleton and asset rigid bodies, in decode_frame_pure's order:
 * id, position, orientation, mean_error, params, tracking_valid. params < 0 means absent
 * (2.5): params and tracking_valid are None. */
static PyObject *rigid_body_head(PyObject *template, const unsigned char *p, double mean_error,
                                 long params)
{
    PyObject *rb = PyDict_Copy(template);
    if (rb == NULL)
        return NULL;
    if (set_steal(rb, KEY_id, PyLong_FromLong(i32_at(p))) < 0
        || set_steal(rb, KEY_position, float_list(p + 4, 3)) < 0
        || set_steal(rb, KEY_orientation, float_list(p + 16, 4)) < 0
        || set_steal(rb, KEY_mean_error, PyFloat_FromDouble(mean_error)) < 0
        || set_steal(rb, KEY_params, params < 0 ? Py_NewRef(Py_None) : PyLong_FromLong(params)) < 0
        || set_steal(rb, KEY_tracking_valid, params < 0 ? Py_NewRef(Py_None) : new_bool(params & 1)) < 0) {
        Py_DECREF(rb);
        return NULL;
    }
    return rb;
}

/* Rigid bodies of the frame or of a skeleton (bones). NULL without an exception set
 * means irregular input. */
static PyObject *rigid_bodies(Reader *r, int32_t n, long flags)
{
    const int with_markers = (flags & RIGID_BODY_MARKERS) != 0;
    const int with_params = (flags & RIGID_BODY_PARAMS) != 0;
    const Py_ssize_t tail = with_params ? 6 : 4; /* mean error [, params] */
    if (!count_fits(r, n, with_markers ? 36 + tail : 38))
        return NULL;
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    for (int32_t i = 0; i < n; i++) {
        const unsigned char *p = r->base + r->pos;
        PyObject *rb;
        if (!with_markers) {
            /* 3.0+: fixed 38-byte record, marker block moved to MODELDEF */
            if (left(r) < 38)
                goto fail;
            rb = rigid_body_head(RIGID_BODY_TEMPLATE, p, f32_at(p + 32), u16_at(p + 36));
            r->pos += 38;
            if (rb == NULL)
                goto fail;
            if (set_steal(rb, KEY_markers, PyList_New(0)) < 0
                || set_steal(rb, KEY_marker_ids, PyList_New(0)) < 0
                || set_steal(rb, KEY_marker_sizes, PyList_New(0)) < 0) {
                Py_DECREF(rb);
                goto fail;
            }
        } else {
            if (left(r) < 36)
                goto fail;
            int32_t m = i32_at(p + 32);
            r->pos += 36;
            if (!count_fits(r, m, 20) || left(r) < 20 * (Py_ssize_t)m + tail)
                goto fail;
            const unsigned char *block = p + 36;           /* positions, ids, sizes */
            const unsigned char *t = block + 20 * (Py_ssize_t)m; /* mean error [, params] */
            rb = rigid_body_head(RIGID_BODY_TEMPLATE, p, f32_at(t), with_params ? (long)u16_at(t + 4) : -1);
            r->pos += 20 * (Py_ssize_t)m + tail;
            if (rb == NULL)
                goto fail;
            if (set_steal(rb, KEY_markers, vec3_list(block, m)) < 0
                || set_steal(rb, KEY_marker_ids, int_list(block + 12 * (Py_ssize_t)m, m)) < 0
                || set_steal(rb, KEY_marker_sizes, float_list(block + 16 * (Py_ssize_t)m, m)) < 0) {
                Py_DECREF(rb);
                goto fail;
            }
        }
        PyList_SET_ITEM(list, i, rb);
    }
    return list;
fail:
    /* items not yet set are NULL, which list dealloc skips */
    Py_DECREF(list);
    return NULL;
}

/* A labeled (or asset) marker: id, model_id, marker_id, position, size, params, residual.
 * params < 0 / has_residual 0 mean absent (None). */
static PyObject *marker(const unsigned char *p, long params, int has_residual)
{
    int32_t id = i32_at(p);
    PyObject *m = PyDict_Copy(MARKER_TEMPLATE);
    if (m == NULL)
        return NULL;
    if (set_steal(m, KEY_id, PyLong_FromLong(id)) < 0
        || set_steal(m, KEY_model_id, PyLong_FromLong(model_id_of(id))) < 0
        || set_steal(m, KEY_marker_id, PyLong_FromLong(id & 0xFFFF)) < 0
        || set_steal(m, KEY_position, float_list(p + 4, 3)) < 0
        || set_steal(m, KEY_size, PyFloat_FromDouble(f32_at(p + 16))) < 0
        || set_steal(m, KEY_params, params < 0 ? Py_NewRef(Py_None) : PyLong_FromLong(params)) < 0
        || set_steal(m, KEY_residual, has_residual ? PyFloat_FromDouble(f32_at(p + 22))
                                                   : Py_NewRef(Py_None)) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}

/* n labeled (or asset) markers: 20 B records (2.5), 22 B with params (2.6+), 26 B with the
 * residual (3.0+). */
static PyObject *markers(Reader *r, int32_t n, int with_params, int with_residual)
{
    const Py_ssize_t record = with_residual ? 26 : with_params ? 22 : 20;
    if (!count_fits(r, n, record))
        return NULL;
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    const unsigned char *p = r->base + r->pos;
    for (int32_t i = 0; i < n; i++, p += record) {
        PyObject *m = marker(p, with_params ? (long)u16_at(p + 20) : -1, with_residual);
        if (m == NULL) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, i, m);
    }
    r->pos += (Py_ssize_t)n * record;
    return list;
}

static PyObject *marker_sets(Reader *r, int32_t n)
{
    if (!count_fits(r, n, 5))
        return NULL;
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    for (int32_t i = 0; i < n; i++) {
        const unsigned char *start = r->base + r->pos;
        const unsigned char *nul = memchr(start, 0, (size_t)left(r));
        if (nul == NULL)
            goto fail;
        Py_ssize_t name_len = nul - start;
        r->pos += name_len + 1;
        if (left(r) < 4)
            goto fail;
        int32_t m = i32_at(nul + 1);
        r->pos += 4;
        if (!count_fits(r, m, 12))
            goto fail;
        PyObject *set = PyDict_New();
        if (set == NULL)
            goto fail;
        PyList_SET_ITEM(list, i, set);  /* the list owns it from here, also on failure */
        if (set_steal(set, KEY_name, PyUnicode_DecodeUTF8((const char *)start, name_len,
                                                          "surrogateescape")) < 0
            || set_steal(set, KEY_markers, vec3_list(nul + 5, m)) < 0)
            goto fail;
        r->pos += 12 * (Py_ssize_t)m;
    }
    return list;
fail:
    Py_DECREF(list);
    return NULL;
}

static PyObject *skeletons(Reader *r, int32_t n, long flags)
{
    if (!count_fits(r, n, 8))
        return NULL;
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    for (int32_t i = 0; i < n; i++) {
        if (left(r) < 8)
            goto fail;
        const unsigned char *p = r->base + r->pos;
        int32_t id = i32_at(p), n_bones = i32_at(p + 4);
        r->pos += 8;
        PyObject *bones = rigid_bodies(r, n_bones, flags);
        if (bones == NULL)
            goto fail;
        PyObject *skeleton = PyDict_New();
        if (skeleton == NULL) {
            Py_DECREF(bones);
            goto fail;
        }
        PyList_SET_ITEM(list, i, skeleton);
        if (set_steal(skeleton, KEY_id, PyLong_FromLong(id)) < 0
            || set_steal(skeleton, KEY_rigid_bodies, bones) < 0)
            goto fail;
    }
    return list;
fail:
    Py_DECREF(list);
    return NULL;
}

static PyObject *assets(Reader *r, int32_t n)
{
    if (!count_fits(r, n, 12))
        return NULL;
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    for (int32_t i = 0; i < n; i++) {
        if (left(r) < 8)
            goto fail;
        const unsigned char *p = r->base + r->pos;
        int32_t id = i32_at(p), n_bodies = i32_at(p + 4);
        r->pos += 8;
        if (!count_fits(r, n_bodies, 38))
            goto fail;
        PyObject *asset = PyDict_New();
        if (asset == NULL)
            goto fail;
        PyList_SET_ITEM(list, i, asset);
        PyObject *bodies = PyList_New(n_bodies);
        if (set_steal(asset, KEY_id, PyLong_FromLong(id)) < 0
            || set_steal(asset, KEY_rigid_bodies, Py_XNewRef(bodies)) < 0) {
            Py_XDECREF(bodies);
            goto fail;
        }
        Py_DECREF(bodies);  /* the asset holds it; filled in place below */
        p = r->base + r->pos;
        for (int32_t k = 0; k < n_bodies; k++, p += 38) {
            PyObject *rb = rigid_body_head(ASSET_RIGID_BODY_TEMPLATE, p, f32_at(p + 32), u16_at(p + 36));
            if (rb == NULL)
                goto fail;
            PyList_SET_ITEM(bodies, k, rb);
        }
        r->pos += 38 * (Py_ssize_t)n_bodies;
        if (left(r) < 4)
            goto fail;
        int32_t n_markers = i32_at(r->base + r->pos);
        r->pos += 4;
        if (set_steal(asset, KEY_markers, markers(r, n_markers, 1, 1)) < 0)
            goto fail;
    }
    return list;
fail:
    Py_DECREF(list);
    return NULL;
}

/* Force plates and devices: id, channels of float32 samples. */
static PyObject *analog(Reader *r, int32_t n)
{
    if (!count_fits(r, n, 8))
        return NULL;
    PyObject *list = PyList_New(n);
    if (list == NULL)
        return NULL;
    for (int32_t i = 0; i < n; i++) {
        if (left(r) < 8)
            goto fail;
        const unsigned char *p = r->base + r->pos;
        int32_t id = i32_at(p), n_channels = i32_at(p + 4);
        r->pos += 8;
        if (!count_fits(r, n_channels, 4))
            goto fail;
        PyObject *item = PyDict_New();
        if (item == NULL)
            goto fail;
        PyList_SET_ITEM(list, i, item);
        PyObject *channels = PyList_New(n_channels);
        if (set_steal(item, KEY_id, PyLong_FromLong(id)) < 0
            || set_steal(item, KEY_channels, Py_XNewRef(channels)) < 0) {
            Py_XDECREF(channels);
            goto fail;
        }
        Py_DECREF(channels);
        for (int32_t c = 0; c < n_channels; c++) {
            if (left(r) < 4)
                goto fail;
            int32_t n_frames = i32_at(r->base + r->pos);
            r->pos += 4;
            if (!count_fits(r, n_frames, 4))
                goto fail;
            PyObject *samples = float_list(r->base + r->pos, n_frames);
            if (samples == NULL)
                goto fail;
            PyList_SET_ITEM(channels, c, samples);
            r->pos += 4 * (Py_ssize_t)n_frames;
        }
    }
    return list;
fail:
    Py_DECREF(list);
    return NULL;
}

/* ------------------------------------------------------------------ the frame */

typedef struct {
    Reader r;
    long flags;
    Py_ssize_t step;        /* a section opens with its count [and, 4.1+, its byte count] */
    Py_ssize_t opens[10];   /* where each section's count sits, then where the suffix starts */
    int n_opens;
} FrameState;

/* Reads the next section's count; 0 when the bytes for it are missing. */
static int open_section(FrameState *s, int32_t *count)
{
    if (left(&s->r) < s->step)
        return 0;
    s->opens[s->n_opens++] = s->r.pos;
    *count = i32_at(s->r.base + s->r.pos);
    s->r.pos += s->step;
    return 1;
}

/* 4.1+: every declared byte count must equal the size of its section's records; a
 * disagreement is kept by the pure decoder as `section_sizes`, so it is left to it. */
static int section_sizes_agree(const FrameState *s)
{
    for (int i = 0; i + 1 < s->n_opens; i++) {
        int32_t declared = i32_at(s->r.base + s->opens[i] + 4);
        if ((int64_t)declared != (int64_t)(s->opens[i + 1] - s->opens[i] - 8))
            return 0;
    }
    return 1;
}

static Py_ssize_t suffix_size(long flags)
{
    return ((flags & LATENCY) ? 4 : 0) + 8
           + ((flags & TIMESTAMP_F64) ? 8 : (flags & TIMESTAMP_F32) ? 4 : 0)
           + ((flags & CAMERA_TIMESTAMPS) ? 24 : 0) + ((flags & PRECISION_TIMESTAMP) ? 8 : 0)
           + ((flags & FRAME_PARAMS) ? 2 : 0) + 4;
}

/* The suffix fields, in decode_frame_pure's key order (SUFFIX_FIELDS, then the params bits). */
enum {
    S_LATENCY, S_TIMECODE, S_TIMECODE_SUBFRAME, S_TIMESTAMP, S_CAMERA_MID_EXPOSURE,
    S_CAMERA_DATA_RECEIVED, S_TRANSMIT_TIMESTAMP, S_PRECISION_SECS, S_PRECISION_FRACTION,
    S_PARAMS, S_RECORDING, S_TRACKED_MODELS_CHANGED, SUFFIX_COUNT
};
static PyObject *SUFFIX_KEYS[SUFFIX_COUNT];

/* Sets every suffix key; None where the version lacks the field. */
static int set_suffix(PyObject *frame, const unsigned char *p, long flags)
{
    PyObject *v[SUFFIX_COUNT] = {NULL};
    int rc = -1;
#define TAKE(slot, expr) do { if ((v[slot] = (expr)) == NULL) goto done; } while (0)
    if (flags & LATENCY) {
        TAKE(S_LATENCY, PyFloat_FromDouble(f32_at(p)));
        p += 4;
    }
    TAKE(S_TIMECODE, PyLong_FromUnsignedLong(u32_at(p)));
    TAKE(S_TIMECODE_SUBFRAME, PyLong_FromUnsignedLong(u32_at(p + 4)));
    p += 8;
    if (flags & TIMESTAMP_F64) {
        TAKE(S_TIMESTAMP, PyFloat_FromDouble(f64_at(p)));
        p += 8;
    } else if (flags & TIMESTAMP_F32) {
        TAKE(S_TIMESTAMP, PyFloat_FromDouble(f32_at(p)));
        p += 4;
    }
    if (flags & CAMERA_TIMESTAMPS) {
        TAKE(S_CAMERA_MID_EXPOSURE, PyLong_FromUnsignedLongLong(u64_at(p)));
        TAKE(S_CAMERA_DATA_RECEIVED, PyLong_FromUnsignedLongLong(u64_at(p + 8)));
        TAKE(S_TRANSMIT_TIMESTAMP, PyLong_FromUnsignedLongLong(u64_at(p + 16)));
        p += 24;
    }
    if (flags & PRECISION_TIMESTAMP) {
        TAKE(S_PRECISION_SECS, PyLong_FromUnsignedLong(u32_at(p)));
        TAKE(S_PRECISION_FRACTION, PyLong_FromUnsignedLong(u32_at(p + 4)));
        p += 8;
    }
    if (flags & FRAME_PARAMS) {
        uint16_t bits = u16_at(p);
        TAKE(S_PARAMS, PyLong_FromLong(bits));
        TAKE(S_RECORDING, new_bool(bits & 0x01));
        TAKE(S_TRACKED_MODELS_CHANGED, new_bool(bits & 0x02));
    }
#undef TAKE
    for (int i = 0; i < SUFFIX_COUNT; i++) {
        if (PyDict_SetItem(frame, SUFFIX_KEYS[i], v[i] != NULL ? v[i] : Py_None) < 0)
            goto done;
    }
    rc = 0;
done:
    for (int i = 0; i < SUFFIX_COUNT; i++)
        Py_XDECREF(v[i]);
    return rc;
}

/* Argument parsing that never raises: an unexpected argument means "let Python decide". */
static int ssize_arg(PyObject *arg, Py_ssize_t *out)
{
    if (!PyLong_CheckExact(arg))
        return 0;
    *out = PyLong_AsSsize_t(arg);
    if (*out == -1 && PyErr_Occurred()) {
        PyErr_Clear();
        return 0;
    }
    return 1;
}

static PyObject *decode_frame(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    (void)module;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "decode_frame(data, off, end, flags) takes 4 arguments");
        return NULL;
    }
    Py_ssize_t off, end, flags_arg;
    if (!PyBytes_CheckExact(args[0]) || !ssize_arg(args[1], &off) || !ssize_arg(args[2], &end)
        || !ssize_arg(args[3], &flags_arg))
        Py_RETURN_NONE;
    if (off < 0 || end < off || end > PyBytes_GET_SIZE(args[0]))
        Py_RETURN_NONE;

    FrameState s = {.r = {(const unsigned char *)PyBytes_AS_STRING(args[0]), off, end},
                    .flags = (long)flags_arg, .n_opens = 0};
    s.step = (s.flags & SECTION_SIZES) ? 8 : 4;
    Reader *r = &s.r;
    PyObject *sets = NULL, *unlabeled = NULL, *bodies = NULL, *skels = NULL, *asset_list = NULL;
    PyObject *labeled = NULL, *plates = NULL, *devs = NULL, *frame = NULL;
    int32_t n;

    if (left(r) < 4)
        goto out;
    int32_t frame_number = i32_at(r->base + r->pos);
    r->pos += 4;

    if (!open_section(&s, &n) || (sets = marker_sets(r, n)) == NULL)
        goto out;
    if (!open_section(&s, &n) || !count_fits(r, n, 12)
        || (unlabeled = vec3_list(r->base + r->pos, n)) == NULL)
        goto out;
    r->pos += 12 * (Py_ssize_t)n;
    if (!open_section(&s, &n) || (bodies = rigid_bodies(r, n, s.flags)) == NULL)
        goto out;
    if (!open_section(&s, &n) || (skels = skeletons(r, n, s.flags)) == NULL)
        goto out;
    if (s.flags & ASSETS) {
        if (!open_section(&s, &n) || (asset_list = assets(r, n)) == NULL)
            goto out;
    } else if ((asset_list = PyList_New(0)) == NULL) {
        goto out;
    }
    if (!open_section(&s, &n)
        || (labeled = markers(r, n, (s.flags & LABELED_MARKER_PARAMS) != 0,
                              (s.flags & LABELED_MARKER_RESIDUAL) != 0)) == NULL)
        goto out;
    if (s.flags & FORCE_PLATES) {
        if (!open_section(&s, &n) || (plates = analog(r, n)) == NULL)
            goto out;
    }
    if (s.flags & DEVICES) {
        if (!open_section(&s, &n) || (devs = analog(r, n)) == NULL)
            goto out;
    }
    /* decode_frame_pure starts with `force_plates = devices = []`: before 2.9 both keys
     * hold one and the same empty list, and from 2.9 to 2.10 devices is a list of its own. */
    if (plates == NULL && (plates = PyList_New(0)) == NULL)
        goto out;
    if (devs == NULL)
        devs = (s.flags & FORCE_PLATES) ? PyList_New(0) : Py_NewRef(plates);
    if (devs == NULL)
        goto out;

    const Py_ssize_t suffix = suffix_size(s.flags);
    if (left(r) != suffix || i32_at(r->base + r->end - 4) != 0)
        goto out;
    if (s.flags & SECTION_SIZES) {
        s.opens[s.n_opens++] = r->pos;
        if (!section_sizes_agree(&s))
            goto out;
    }

    frame = PyDict_Copy(FRAME_TEMPLATE);
    if (frame == NULL)
        goto out;
    if (PyDict_SetItem(frame, KEY_message, FRAMEOFDATA_TEXT) < 0
        || set_steal(frame, KEY_frame, PyLong_FromLong(frame_number)) < 0
        || PyDict_SetItem(frame, KEY_marker_sets, sets) < 0
        || PyDict_SetItem(frame, KEY_unlabeled_markers, unlabeled) < 0
        || PyDict_SetItem(frame, KEY_rigid_bodies, bodies) < 0
        || PyDict_SetItem(frame, KEY_skeletons, skels) < 0
        || PyDict_SetItem(frame, KEY_assets, asset_list) < 0
        || PyDict_SetItem(frame, KEY_labeled_markers, labeled) < 0
        || PyDict_SetItem(frame, KEY_force_plates, plates) < 0
        || PyDict_SetItem(frame, KEY_devices, devs) < 0
        || set_suffix(frame, r->base + r->pos, s.flags) < 0)
        Py_CLEAR(frame);

out:
    Py_XDECREF(sets); Py_XDECREF(unlabeled); Py_XDECREF(bodies); Py_XDECREF(skels);
    Py_XDECREF(asset_list); Py_XDECREF(labeled); Py_XDECREF(plates); Py_XDECREF(devs);
    if (frame != NULL)
        return frame;
    if (PyErr_Occurred())   /* the C API failed (memory): a real error */
        return NULL;
    Py_RETURN_NONE;         /* irregular bytes: the pure decoder says why */
}

/* ------------------------------------------------------------------ module */

static PyObject *dict_template(PyObject *const *keys, size_t n)
{
    PyObject *d = PyDict_New();
    if (d == NULL)
        return NULL;
    for (size_t i = 0; i < n; i++) {
        if (PyDict_SetItem(d, keys[i], Py_None) < 0) {
            Py_DECREF(d);
            return NULL;
        }
    }
    return d;
}

static int make_templates(void)
{
    PyObject *rigid_body[] = {KEY_id, KEY_position, KEY_orientation, KEY_mean_error, KEY_params,
                              KEY_tracking_valid, KEY_markers, KEY_marker_ids, KEY_marker_sizes};
    PyObject *marker_keys[] = {KEY_id, KEY_model_id, KEY_marker_id, KEY_position, KEY_size,
                               KEY_params, KEY_residual};
    PyObject *frame[2 + 8 + SUFFIX_COUNT] = {
        KEY_message, KEY_frame, KEY_marker_sets, KEY_unlabeled_markers, KEY_rigid_bodies,
        KEY_skeletons, KEY_assets, KEY_labeled_markers, KEY_force_plates, KEY_devices,
    };
    memcpy(frame + 10, SUFFIX_KEYS, sizeof SUFFIX_KEYS);
    /* asset rigid bodies: the frame's without the 2.x marker block */
    RIGID_BODY_TEMPLATE = dict_template(rigid_body, 9);
    ASSET_RIGID_BODY_TEMPLATE = dict_template(rigid_body, 6);
    MARKER_TEMPLATE = dict_template(marker_keys, 7);
    FRAME_TEMPLATE = dict_template(frame, sizeof frame / sizeof frame[0]);
    return RIGID_BODY_TEMPLATE && ASSET_RIGID_BODY_TEMPLATE && MARKER_TEMPLATE && FRAME_TEMPLATE ? 0 : -1;
}

static PyMethodDef methods[] = {
    {"decode_frame", (PyCFunction)(void (*)(void))decode_frame, METH_FASTCALL,
     "decode_frame(data: bytes, off: int, end: int, flags: int) -> dict | None\n\n"
     "The FRAMEOFDATA payload data[off:end] as frame_decode.decode_frame_pure decodes it,\n"
     "or None when anything is irregular (the pure decoder then raises or keeps extras)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT,
    .m_name = "pbdcell.natnet._frame_fast",
    .m_doc = "Compiled NAT_FRAMEOFDATA decoder (see frame_decode.py).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__frame_fast(void)
{
#define INTERN_KEY(k) if ((KEY_##k = PyUnicode_InternFromString(#k)) == NULL) return NULL;
    KEYS(INTERN_KEY)
#undef INTERN_KEY
    if ((FRAMEOFDATA_TEXT = PyUnicode_InternFromString("FRAMEOFDATA")) == NULL)
        return NULL;
    PyObject *suffix_keys[SUFFIX_COUNT] = {
        KEY_latency, KEY_timecode, KEY_timecode_subframe, KEY_timestamp, KEY_camera_mid_exposure,
        KEY_camera_data_received, KEY_transmit_timestamp, KEY_precision_timestamp_secs,
        KEY_precision_timestamp_fraction, KEY_params, KEY_recording, KEY_tracked_models_changed,
    };
    memcpy(SUFFIX_KEYS, suffix_keys, sizeof SUFFIX_KEYS);
    if (make_templates() < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module_def);
    if (m == NULL)
        return NULL;
#define ADD_FLAG(name) if (PyModule_AddIntConstant(m, #name, name) < 0) goto fail;
    ADD_FLAG(RIGID_BODY_MARKERS) ADD_FLAG(RIGID_BODY_PARAMS) ADD_FLAG(LABELED_MARKER_PARAMS)
    ADD_FLAG(LABELED_MARKER_RESIDUAL) ADD_FLAG(FORCE_PLATES) ADD_FLAG(DEVICES) ADD_FLAG(ASSETS)
    ADD_FLAG(SECTION_SIZES) ADD_FLAG(LATENCY) ADD_FLAG(TIMESTAMP_F32) ADD_FLAG(TIMESTAMP_F64)
    ADD_FLAG(CAMERA_TIMESTAMPS) ADD_FLAG(PRECISION_TIMESTAMP) ADD_FLAG(FRAME_PARAMS)
#undef ADD_FLAG
    return m;
fail:
    Py_DECREF(m);
    return NULL;
}
