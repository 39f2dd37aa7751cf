/* The inner loops of motionsphere's text readers and writer, compiled.
 *
 *   find(data, limit, start, stop, values)  offsets of bytes below `limit` (or in `values`)
 *   decimals(data, starts, ends, out)       decimal tokens -> doubles, with float()'s bits
 *   table(data, at, columns, seps, out)     rows of plain decimals -> doubles
 *   sensors(data, at, frames, names, ...)   a .sensors body in TotalCapture's layout -> doubles
 *   splice(src, starts, stops, values, d)   src with each span replaced by a value, d decimals
 *
 * Everything around them (which layout a file has, what its fields mean, every error message)
 * stays in Python; these functions only scan, parse and format, and report what they cannot do
 * so that the Python path decides.  No numpy C API: arrays cross as buffers (int32 or int64
 * offsets, float64 values, C-contiguous), so the module builds with nothing but Python's
 * headers.  Each function holds the GIL throughout (they are short and allocate Python
 * objects as they go).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <string.h>

/* Exact powers of ten as doubles: 10**k for k <= 22 has an exact double. */
static const double POW10[23] = {
    1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
};

/* Offset i of an int32 or int64 buffer (offsets are int32 for data under 2 GB: half the memory). */
static inline int64_t offset_at(const Py_buffer *b, Py_ssize_t i) {
    return b->itemsize == 4 ? (int64_t)((const int32_t *)b->buf)[i] : ((const int64_t *)b->buf)[i];
}

static int get_offsets(PyObject *obj, Py_buffer *view, const char *what) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
    if (!(view->itemsize == 4 || view->itemsize == 8) || view->format == NULL ||
        !strchr("ilqn", view->format[strlen(view->format) - 1])) {
        PyErr_Format(PyExc_TypeError, "%s: expected int32 or int64 offsets", what);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static int get_buffer(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t itemsize,
                      const char *what) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return -1;
    if (itemsize && view->itemsize != itemsize) {
        PyErr_Format(PyExc_TypeError, "%s: expected items of %zd bytes", what, itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------------------------ find */
static PyObject *ctext_find(PyObject *Py_UNUSED(self), PyObject *args) {
    Py_buffer data;
    int limit;
    Py_ssize_t start, stop;
    const char *values = NULL;
    Py_ssize_t n_values = 0;
    if (!PyArg_ParseTuple(args, "y*inn|y#", &data, &limit, &start, &stop, &values, &n_values))
        return NULL;
    if (start < 0) start = 0;
    if (stop > data.len) stop = data.len;
    const unsigned char *p = (const unsigned char *)data.buf;
    unsigned char table[256];
    memset(table, 0, sizeof table);
    for (int c = 0; c < limit && c < 256; c++) table[c] = 1;
    for (Py_ssize_t i = 0; i < n_values; i++) table[(unsigned char)values[i]] = 1;
    /* Offsets grow in a bytearray (returned as it is: numpy views it without a copy). */
    const int wide = data.len >= ((Py_ssize_t)1 << 31);
    const Py_ssize_t size = wide ? 8 : 4;
    Py_ssize_t cap = 1 << 12, n = 0;
    PyObject *out = PyByteArray_FromStringAndSize(NULL, cap * size);
    if (out == NULL) goto fail;
    char *o = PyByteArray_AS_STRING(out);
#define PUSH(offset)                                                                   \
    do {                                                                               \
        if (n == cap) {                                                                \
            if (PyByteArray_Resize(out, 2 * cap * size) < 0) goto fail;                \
            cap *= 2;                                                                  \
            o = PyByteArray_AS_STRING(out);                                            \
        }                                                                              \
        if (wide) ((int64_t *)o)[n++] = (offset);                                      \
        else ((int32_t *)o)[n++] = (int32_t)(offset);                                  \
    } while (0)
    if (limit <= 0 && n_values == 1) {  /* one byte value: memchr, many bytes a step */
        const unsigned char *at = p + start, *end = p + (stop > start ? stop : start);
        while (at < end) {
            const unsigned char *hit = memchr(at, values[0], (size_t)(end - at));
            if (hit == NULL) break;
            PUSH(hit - p);
            at = hit + 1;
        }
    } else {
        for (Py_ssize_t i = start; i < stop; i++)
            if (table[p[i]]) PUSH(i);
    }
#undef PUSH
    if (PyByteArray_Resize(out, n * size) < 0) goto fail;
    PyBuffer_Release(&data);
    return out;
fail:
    Py_XDECREF(out);
    PyBuffer_Release(&data);
    return NULL;
}

/* -------------------------------------------------------------------------------- decimals */
/* The double nearest m / 10**k for a mantissa m >= 2**53 (k <= 22), or 0 where that is not
 * decided here.  q = fl(fl(m) / 10**k) is within two units in the last place of x = m / 10**k;
 * the residual m - q·10**k is computed without rounding (q·10**k = p + e exactly by fma,
 * fl(m) - p exact by Sterbenz's lemma, m - fl(m) an exact small integer), so
 * t = (x - q) / ulp(q) is known to ~1e-15 and the nearest double is q + rint(t)·ulp(q) — unless
 * t is within 1e-6 of a half (a near tie) or the step leaves q's binade (where ulp changes). */
static int divide_exactly(uint64_t m, int k, double *out) {
    const double scale = POW10[k];
    const double mh = (double)m;
    const double ml = (double)(int64_t)(m - (uint64_t)mh);
    const double q = mh / scale;
    const double p = q * scale;
    const double e = fma(q, scale, -p);
    const double ulp = nextafter(q, INFINITY) - q;
    const double t = ((mh - p) + (ml - e)) / (ulp * scale);
    const double j = rint(t);
    const double x = q + j * ulp;
    int exponent;
    if (fabs(fabs(t - j) - 0.5) < 1e-6 || nextafter(x, INFINITY) - x != ulp) return 0;
    if (t < 0 && frexp(q, &exponent) == 0.5) return 0;  /* below a power of two ulp halves */
    *out = x;
    return 1;
}

/* A decimal the fast paths below do not decide is parsed by the C library's strtod in the
 * "C" locale (correctly rounded in glibc, musl and macOS, like Python's float()); elsewhere it
 * is left to the caller. */
#if defined(__GLIBC__) || defined(__APPLE__) || defined(__linux__)
#include <locale.h>
#include <stdlib.h>
#ifdef __APPLE__
#include <xlocale.h>
#endif
static locale_t c_locale = (locale_t)0;
static int exact_strtod(const unsigned char *p, Py_ssize_t len, double *out) {
    char text[128];
    if (len >= (Py_ssize_t)sizeof text) return 0;
    if (c_locale == (locale_t)0) {
        c_locale = newlocale(LC_ALL_MASK, "C", (locale_t)0);
        if (c_locale == (locale_t)0) return 0;
    }
    memcpy(text, p, (size_t)len);
    text[len] = 0;
    char *end;
    *out = strtod_l(text, &end, c_locale);
    return end == text + len;
}
#else
static int exact_strtod(const unsigned char *p, Py_ssize_t len, double *out) {
    (void)p; (void)len; (void)out;
    return 0;
}
#endif

/* Eight ASCII digits p[0:8] as their value (Lemire's three multiply-shifts), or -1 if one of
 * the eight bytes is not a digit. */
static inline int64_t eight_digits(const unsigned char *p) {
    uint64_t w;
    memcpy(&w, p, 8);
    if (((w & 0xF0F0F0F0F0F0F0F0ULL) |
         (((w + 0x0606060606060606ULL) & 0xF0F0F0F0F0F0F0F0ULL) >> 4)) != 0x3333333333333333ULL)
        return -1;
    w = ((w & 0x0F0F0F0F0F0F0F0FULL) * 2561) >> 8;
    w = ((w & 0x00FF00FF00FF00FFULL) * 6553601) >> 16;
    return (int64_t)(((w & 0x0000FFFF0000FFFFULL) * 42949672960001ULL) >> 32);
}

/* The value of the decimal p[0:len] — [-]digits[.digits][(e|E)[+|-]digits], at least one
 * mantissa digit — correctly rounded (float()'s bits), in *out; 0 if the token has another
 * form (nan, inf, a plus sign, a name: the caller parses those).  Up to 19 mantissa digits
 * times 10**±22 are decided here exactly (eight fraction digits at a time where there are
 * eight); any other such decimal by exact_strtod. */
static int plain_decimal(const unsigned char *p, Py_ssize_t len, double *out) {
    Py_ssize_t i = 0;
    const int negative = len > 0 && p[0] == '-';
    i += negative;
    uint64_t m = 0;
    int digits = 0, frac = 0;
    unsigned d;
    for (; i < len && (d = (unsigned)p[i] - '0') <= 9; i++, digits++) m = m * 10 + d;
    if (i < len && p[i] == '.') {
        i++;
        int64_t eight;
        while (len - i >= 8 && digits <= 11 && (eight = eight_digits(p + i)) >= 0) {
            m = m * 100000000 + (uint64_t)eight;
            i += 8, digits += 8, frac += 8;
        }
        for (; i < len && (d = (unsigned)p[i] - '0') <= 9; i++, digits++, frac++) m = m * 10 + d;
    }
    if (digits == 0) return 0;
    int exponent = 0;
    if (i < len) {  /* only an exponent may follow: e, a sign, digits */
        if ((p[i] | 0x20) != 'e' || ++i == len) return 0;
        const int minus = p[i] == '-';
        if (p[i] == '-' || p[i] == '+') i++;
        const Py_ssize_t first = i;
        for (; i < len; i++) {
            d = (unsigned)p[i] - '0';
            if (d > 9) return 0;
            if (exponent < 100000) exponent = exponent * 10 + (int)d;
        }
        if (i == first) return 0;
        if (minus) exponent = -exponent;
    }
    /* The value is m · 10**scale; with more than 19 digits m has wrapped: exact_strtod. */
    const int scale = exponent - frac;
    double v;
    if (digits > 19) {
        return exact_strtod(p, len, out);
    } else if (m == 0) {
        v = 0.0;
    } else if (scale >= -22 && scale <= 22 && m < ((uint64_t)1 << 53)) {
        /* exact operands: one IEEE operation rounds once (Clinger's fast path) */
        v = scale < 0 ? (double)m / POW10[-scale] : (double)m * POW10[scale];
    } else if (!(scale >= -22 && scale <= 0 && divide_exactly(m, -scale, &v))) {
        return exact_strtod(p, len, out);
    }
    *out = negative ? -v : v;
    return 1;
}

static PyObject *ctext_decimals(PyObject *Py_UNUSED(self), PyObject *args) {
    Py_buffer data, starts, ends, out;
    PyObject *py_data, *py_starts, *py_ends, *py_out;
    if (!PyArg_ParseTuple(args, "OOOO", &py_data, &py_starts, &py_ends, &py_out)) return NULL;
    if (get_buffer(py_data, &data, 0, 0, "data") < 0) return NULL;
    if (get_offsets(py_starts, &starts, "starts") < 0) goto f0;
    if (get_offsets(py_ends, &ends, "ends") < 0) goto f1;
    if (get_buffer(py_out, &out, 1, 8, "out") < 0) goto f2;
    Py_ssize_t n = starts.len / starts.itemsize;
    if (ends.len / ends.itemsize != n || out.len / 8 != n) {
        PyErr_SetString(PyExc_ValueError, "starts, ends and out must have the same length");
        goto f3;
    }
    const unsigned char *p = (const unsigned char *)data.buf;
    double *v = (double *)out.buf;
    /* Tokens not parsed here: their indices, for the caller's general parser. */
    Py_ssize_t cap = 64, n_other = 0;
    PyObject *others = PyByteArray_FromStringAndSize(NULL, cap * 8);
    if (others == NULL) goto f3;
    for (Py_ssize_t i = 0; i < n; i++) {
        int64_t a = offset_at(&starts, i), b = offset_at(&ends, i);
        if (a < 0 || b > data.len || b < a || !plain_decimal(p + a, b - a, v + i)) {
            if (a < 0 || b > data.len || b < a) {
                PyErr_Format(PyExc_ValueError, "token %zd spans %lld:%lld outside the data", i,
                             (long long)a, (long long)b);
                Py_DECREF(others);
                goto f3;
            }
            if (n_other == cap) {
                if (PyByteArray_Resize(others, 2 * cap * 8) < 0) { Py_DECREF(others); goto f3; }
                cap *= 2;
            }
            ((int64_t *)PyByteArray_AS_STRING(others))[n_other++] = i;
            v[i] = NAN;
        }
    }
    if (PyByteArray_Resize(others, n_other * 8) < 0) { Py_DECREF(others); goto f3; }
    PyBuffer_Release(&out);
    PyBuffer_Release(&ends);
    PyBuffer_Release(&starts);
    PyBuffer_Release(&data);
    return others;
f3:
    PyBuffer_Release(&out);
f2:
    PyBuffer_Release(&ends);
f1:
    PyBuffer_Release(&starts);
f0:
    PyBuffer_Release(&data);
    return NULL;
}

/* ---------------------------------------------------------------------------------- splice */
/* ----------------------------------------------------------------------------------- table */
/* Rows of `columns` plain decimals from byte `at` on, the numbers of a row separated by one
 * byte of `separators`, each row ended by \n (the last may end the data instead), into out
 * (row-major, room for out.len / (8 · columns) rows).  Returns the rows read, or -1 at the
 * first byte out of that layout, a token plain_decimal does not decide, or too many rows. */
static PyObject *ctext_table(PyObject *Py_UNUSED(self), PyObject *args) {
    Py_buffer data, out;
    Py_ssize_t at;
    int columns;
    const char *separators;
    Py_ssize_t n_separators;
    if (!PyArg_ParseTuple(args, "y*niy#w*", &data, &at, &columns, &separators, &n_separators,
                          &out))
        return NULL;
    if (out.len % 8) {
        PyErr_SetString(PyExc_TypeError, "out must hold float64 values");
        PyBuffer_Release(&out);
        PyBuffer_Release(&data);
        return NULL;
    }
    unsigned char is_separator[256];
    memset(is_separator, 0, sizeof is_separator);
    for (Py_ssize_t j = 0; j < n_separators; j++) is_separator[(unsigned char)separators[j]] = 1;
    const unsigned char *p = (const unsigned char *)data.buf;
    const Py_ssize_t len = data.len;
    double *v = (double *)out.buf;
    const Py_ssize_t room = columns > 0 ? out.len / (8 * (Py_ssize_t)columns) : 0;
    Py_ssize_t rows = 0, i = at;
    while (i < len) {
        if (rows == room) { rows = -1; break; }
        for (int c = 0; c < columns; c++) {
            Py_ssize_t a = i;
            while (i < len && p[i] > ' ') i++;  /* a token ends at a blank, line end or EOF */
            if (!plain_decimal(p + a, i - a, v++)) { rows = -1; goto done; }
            if (c < columns - 1) {
                if (i >= len || !is_separator[p[i]]) { rows = -1; goto done; }
                i++;
            }
        }
        if (i < len && p[i] != '\n') { rows = -1; break; }
        i++;  /* the line end (or one past the data's end) */
        rows++;
    }
done:
    PyBuffer_Release(&out);
    PyBuffer_Release(&data);
    return PyLong_FromSsize_t(rows);
}

/* --------------------------------------------------------------------------------- sensors */
/* The body of a .sensors file in the layout TotalCapture writes, from byte `at` on: per frame
 * its number (1-8 digits) alone on a line, then one line per sensor, its name (frame 1's, in
 * frame 1's order), then `fields` numbers [-]digits.dddd (1-9 integer digits, exactly k decimals,
 * k <= 8), each after a
 * tab, the line ended by \n (the very last line may end the data).  Each line's first four
 * values go to quats (frames · sensors · 4), the rest to channels (frames · sensors ·
 * (fields - 4)), frame numbers to numbers.  False at the first byte out of that
 * layout, for the caller's general parser to read (and name what is wrong). */
static PyObject *ctext_sensors(PyObject *Py_UNUSED(self), PyObject *args) {
    Py_buffer data, quats, channels, numbers;
    Py_ssize_t at, n_frames;
    PyObject *names;
    int fields, k;
    if (!PyArg_ParseTuple(args, "y*nnO!iiw*w*w*", &data, &at, &n_frames, &PyTuple_Type, &names,
                          &fields, &k, &quats, &channels, &numbers))
        return NULL;
    Py_ssize_t n_sensors = PyTuple_GET_SIZE(names);
    int ok = 0;
    if (k < 1 || k > 8) {
        PyErr_SetString(PyExc_ValueError, "decimals must be 1 ... 8");
        goto done;
    }
    if (fields < 4 || quats.len != n_frames * n_sensors * 4 * 8 ||
        channels.len != n_frames * n_sensors * (fields - 4) * 8 || numbers.len != n_frames * 8) {
        PyErr_SetString(PyExc_ValueError, "quats, channels or numbers has the wrong size");
        goto done;
    }
    for (Py_ssize_t s = 0; s < n_sensors; s++) {
        if (!PyBytes_Check(PyTuple_GET_ITEM(names, s))) {
            PyErr_SetString(PyExc_TypeError, "names must be bytes");
            goto done;
        }
    }
    const unsigned char *p = (const unsigned char *)data.buf;
    const Py_ssize_t len = data.len;
    double *q = (double *)quats.buf, *ch = (double *)channels.buf;
    int64_t *frame = (int64_t *)numbers.buf;
    Py_ssize_t i = at;
    for (Py_ssize_t f = 0; f < n_frames; f++) {
        int64_t number = 0;
        Py_ssize_t first = i;
        while (i < len && (unsigned)p[i] - '0' <= 9 && i - first < 8)
            number = number * 10 + (p[i++] - '0');
        if (i == first || i >= len || p[i] != '\n') goto done;
        frame[f] = number;
        i++;
        for (Py_ssize_t s = 0; s < n_sensors; s++) {
            PyObject *name = PyTuple_GET_ITEM(names, s);
            Py_ssize_t n = PyBytes_GET_SIZE(name);
            if (i + n >= len || memcmp(p + i, PyBytes_AS_STRING(name), (size_t)n) != 0)
                goto done;
            i += n;
            for (int c = 0; c < fields; c++) {
                /* \t[-]digits.dddd: the integer part (1-9 digits) and the k decimals read
                 * as one integer m < 10**17, then m / 10**k (exact below 2**53: one rounding).
                 * Its own loop, not plain_decimal after a token scan: that took 0.093 s on
                 * the 10-minute capture against this loop's 0.062 s. */
                if (i >= len || p[i] != '\t') goto done;
                i++;
                int negative = i < len && p[i] == '-';
                i += negative;
                uint64_t m = 0;
                Py_ssize_t a = i;
                while (i < len && (unsigned)p[i] - '0' <= 9 && i - a < 9) m = m * 10 + (p[i++] - '0');
                if (i == a || i + k >= len || p[i] != '.') goto done;
                i++;
                for (int j = 0; j < k; j++, i++) {
                    unsigned d = (unsigned)p[i] - '0';
                    if (d > 9) goto done;
                    m = m * 10 + d;
                }
                if (m >= ((uint64_t)1 << 53)) goto done;
                double x = (double)m / POW10[k];
                if (c < 4) *q++ = negative ? -x : x;
                else *ch++ = negative ? -x : x;
            }
            int last = f == n_frames - 1 && s == n_sensors - 1;
            if (i < len && p[i] == '\n') i++;
            else if (!(last && i == len)) goto done;
        }
    }
    ok = i == len;
done:
    PyBuffer_Release(&numbers);
    PyBuffer_Release(&channels);
    PyBuffer_Release(&quats);
    PyBuffer_Release(&data);
    if (PyErr_Occurred()) return NULL;
    return PyBool_FromLong(ok);
}

/* Longest text fixed_text writes for a value whose scaled magnitude is below 2**53. */
#define SHORT_TEXT(d) (22 + (d))
/* Longest text of any double with d decimals ("-", 309 digits, ".", d decimals). */
#define LONG_TEXT(d) (312 + (d))

static int is_long(double x, int d) {
    return isfinite(x) && !(rint(fabs(x) * POW10[d]) < 9007199254740992.0);
}

/* Write x as the vectorised writer does: rint(|x|·10**d) / 10**d with d decimals, the sign of
 * a negative x (also when it rounds to 0, and -0.0), nan, inf, -inf; a value whose scaled
 * magnitude is 2**53 or more (no longer an exact integer path) as printf's exact "%.{d}f".
 * Returns the bytes written. */
static int fixed_text(double x, int d, char *o) {
    if (isnan(x)) { memcpy(o, "nan", 3); return 3; }
    int n = 0;
    if (signbit(x)) o[n++] = '-';
    double a = fabs(x);
    if (isinf(a)) { memcpy(o + n, "inf", 3); return n + 3; }
    double scaled = rint(a * POW10[d]);
    if (!(scaled < 9007199254740992.0)) {
        char tmp[LONG_TEXT(18) + 8];
        int len = snprintf(tmp, sizeof tmp, "%.*f", d, a);
        for (int k = 0; k < len; k++) o[n + k] = tmp[k] == ',' ? '.' : tmp[k];  /* any locale */
        return n + len;
    }
    uint64_t v = (uint64_t)scaled;
    uint64_t scale = 1;
    for (int k = 0; k < d; k++) scale *= 10;
    uint64_t whole = v / scale, fraction = v % scale;
    char tmp[24];
    int t = 0;
    do { tmp[t++] = (char)('0' + whole % 10); whole /= 10; } while (whole);
    while (t) o[n++] = tmp[--t];
    if (d > 0) {
        o[n++] = '.';
        for (int k = d - 1; k >= 0; k--) { o[n + k] = (char)('0' + fraction % 10); fraction /= 10; }
        n += d;
    }
    return n;
}

static PyObject *ctext_splice(PyObject *Py_UNUSED(self), PyObject *args) {
    Py_buffer src, starts, stops, values;
    PyObject *py_src, *py_starts, *py_stops, *py_values;
    int d;
    if (!PyArg_ParseTuple(args, "OOOOi", &py_src, &py_starts, &py_stops, &py_values, &d))
        return NULL;
    if (d < 0 || d > 18) {
        PyErr_SetString(PyExc_ValueError, "decimals must be 0 ... 18");
        return NULL;
    }
    if (get_buffer(py_src, &src, 0, 0, "src") < 0) return NULL;
    if (get_offsets(py_starts, &starts, "starts") < 0) goto f0;
    if (get_offsets(py_stops, &stops, "stops") < 0) goto f1;
    if (get_buffer(py_values, &values, 0, 8, "values") < 0) goto f2;
    PyObject *result = NULL;
    Py_ssize_t n = starts.len / starts.itemsize;
    const double *v = (const double *)values.buf;
    const char *p = (const char *)src.buf;
    if (stops.len / stops.itemsize != n || values.len / 8 != n) {
        PyErr_SetString(PyExc_ValueError, "starts, stops and values must have the same length");
        goto f3;
    }
    /* Spans must be in order, inside src and not overlapping; the output size is then bounded
     * by src plus the longest text a value can take (sign, 19 digits, point, decimals). */
    Py_ssize_t removed = 0, room = 0;
    for (Py_ssize_t i = 0, previous = 0; i < n; i++) {
        int64_t a = offset_at(&starts, i), b = offset_at(&stops, i);
        if (a > b || a < previous || b > src.len) {
            PyErr_Format(PyExc_ValueError, "span %zd (%lld:%lld) out of order or outside src",
                         i, (long long)a, (long long)b);
            goto f3;
        }
        removed += b - a;
        previous = b;
        room += is_long(v[i], d) ? LONG_TEXT(d) : SHORT_TEXT(d);
    }
    room += src.len - removed;
    result = PyBytes_FromStringAndSize(NULL, room);
    if (result == NULL) goto f3;
    char *o = PyBytes_AS_STRING(result);
    Py_ssize_t at = 0, w = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        int64_t a = offset_at(&starts, i);
        memcpy(o + w, p + at, (size_t)(a - at));
        w += a - at;
        w += fixed_text(v[i], d, o + w);
        at = offset_at(&stops, i);
    }
    memcpy(o + w, p + at, (size_t)(src.len - at));
    w += src.len - at;
    if (_PyBytes_Resize(&result, w) < 0) result = NULL;
f3:
    PyBuffer_Release(&values);
f2:
    PyBuffer_Release(&stops);
f1:
    PyBuffer_Release(&starts);
f0:
    PyBuffer_Release(&src);
    return result;
}

static PyMethodDef methods[] = {
    {"find", ctext_find, METH_VARARGS,
     "find(data, limit, start, stop, values=b'') -> bytearray of offsets (int32 under 2 GB, else\n"
     "int64) of the bytes in\n"
     "data[start:stop] below limit or among values."},
    {"decimals", ctext_decimals, METH_VARARGS,
     "decimals(data, starts, ends, out) -> bytearray of int64 indices of the tokens not parsed.\n"
     "out[i] = float(data[starts[i]:ends[i]]) for tokens [-]digits[.digits][e[+-]digits]; the\n"
     "others (nan, inf, a plus sign, names) are left NaN and listed."},
    {"table", ctext_table, METH_VARARGS,
     "table(data, at, columns, separators, out) -> rows read, or -1: rows of columns plain\n"
     "decimals from byte at on, one separator byte between numbers, \\n after each row."},
    {"sensors", ctext_sensors, METH_VARARGS,
     "sensors(data, at, frames, names, fields, decimals, quats, channels, numbers) -> bool:\n"
     "the body of a .sensors file in TotalCapture's own layout parsed into quats, channels\n"
     "and numbers; False if the text leaves that layout anywhere."},
    {"splice", ctext_splice, METH_VARARGS,
     "splice(src, starts, stops, values, decimals) -> bytes: src with src[starts[i]:stops[i]]\n"
     "replaced by values[i] printed with that many decimals."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_ctext",
    "Compiled inner loops of motionsphere's text readers and writer (scan, parse, format).",
    -1, methods,
};

PyMODINIT_FUNC PyInit__ctext(void) { return PyModule_Create(&module); }
