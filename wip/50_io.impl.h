/* =========================================================================
 * >>io   PLY, OBJ, XYZ, LAS readers and writers; segment text files    [impl]
 * =========================================================================
 * Every reader pulls bytes from a psimp__io_src: a window over a memory buffer, or over a FILE
 * refilled in 1 MiB chunks (grown only to hold one line or token, so lines of any length work).
 * Header counts are checked against the bytes that remain before anything is reserved; when the
 * size is unknown (a pipe) arrays grow by doubling, so memory stays proportional to the input.
 * Numbers: Clinger's fast path (integer mantissa <= 2^53, |exp10| <= 22: one correctly rounded
 * operation) else strtod on a copy with the locale's decimal point, so that setlocale() in the
 * host program does not break parsing. Binary PLY vertices with fixed-size rows in host byte
 * order take specialised loops (float or double x y z first; float x y z [nx ny nz] + small-int
 * label anywhere); other layouts go through one generic loader per value. */
#include <stdarg.h>
#include <locale.h>

#ifndef PSIMP__IO_CHUNK /* private; the tests and fuzzers shrink it to stress the refills */
#define PSIMP__IO_CHUNK ((size_t)1 << 20)
#endif

/* Large outputs (>= 32 MiB, e.g. 10 M points) spend most of their read time in first-touch page
 * faults on VMs. The header includes only the C library, so the platform hint is the user's:
 * define POLYSIMP_ADVISE_LARGE(ptr, bytes) in the implementation file, for example on Linux to
 * madvise((void *)aligned_ptr, bytes, MADV_HUGEPAGE) (bench/bench_io.c shows how); the default
 * does nothing. It is called on the page-aligned interior of each large output block. */
PSIMP__MAYBE_UNUSED static void psimp__io_hint_huge(void *p, size_t bytes)
{
#ifdef POLYSIMP_ADVISE_LARGE
    if (p && bytes >= ((size_t)32 << 20)) {
        uintptr_t a = ((uintptr_t)p + 4095u) & ~(uintptr_t)4095u;
        uintptr_t e = ((uintptr_t)p + bytes) & ~(uintptr_t)4095u;
        if (e > a) POLYSIMP_ADVISE_LARGE((void *)a, (size_t)(e - a));
    }
#else
    (void)p;
    (void)bytes;
#endif
}

/* ---- diagnostics: a tiny formatter (no stdio needed): %s, %z size_t, %d int, %t token (quoted) ---- */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_fail(psimp_diag *diag, psimp_result r, size_t line, size_t off,
                                   const char *fmt, ...)
{
    char buf[256];
    size_t n = 0;
    va_list ap;
    if (!diag) return r;
    va_start(ap, fmt);
    for (; *fmt && n < sizeof(buf) - 1; ++fmt) {
        char num[24];
        const char *s = num;
        size_t slen = 0, k;
        if (*fmt != '%' || !fmt[1]) { buf[n++] = *fmt; continue; }
        ++fmt;
        if (*fmt == 's') {
            s = va_arg(ap, const char *);
            if (!s) s = "(null)";
            slen = strlen(s);
        } else if (*fmt == 'z' || *fmt == 'd') {
            unsigned long long v;
            int neg = 0, i = (int)sizeof(num);
            if (*fmt == 'z') v = (unsigned long long)va_arg(ap, size_t);
            else {
                int d = va_arg(ap, int);
                neg = d < 0;
                v = neg ? (unsigned long long)(-(long long)d) : (unsigned long long)d;
            }
            do { num[--i] = (char)('0' + (int)(v % 10u)); v /= 10u; } while (v);
            if (neg) num[--i] = '-';
            s = num + i;
            slen = sizeof(num) - (size_t)i;
        } else if (*fmt == 't') { /* (const char *, size_t): quoted, shortened, printable */
            const char *t = va_arg(ap, const char *);
            size_t tn = va_arg(ap, size_t);
            size_t lim = tn > 40 ? 37 : tn;
            buf[n++] = '\'';
            for (k = 0; k < lim && n < sizeof(buf) - 1; ++k) {
                unsigned char c = (unsigned char)t[k];
                buf[n++] = (c >= 32 && c < 127) ? (char)c : '?';
            }
            s = tn > lim ? "...'" : "'";
            slen = strlen(s);
        } else { buf[n++] = *fmt; continue; }
        for (k = 0; k < slen && n < sizeof(buf) - 1; ++k) buf[n++] = s[k];
    }
    va_end(ap);
    buf[n] = '\0';
    psimp__diag_set(diag, line, off, buf);
    return r;
}

PSIMP__MAYBE_UNUSED static void psimp__io_diag_reset(psimp_diag *diag)
{
    if (diag) memset(diag, 0, sizeof(*diag));
}

/* ---- numbers ---- */
static const double psimp__io_pow10[23] = {
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

PSIMP__MAYBE_UNUSED static int psimp__io_ieq(const char *s, size_t n, const char *word)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        char c = s[i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (!word[i] || c != word[i]) return 0;
    }
    return word[n] == '\0';
}

/* Parses a whole token as a decimal number. Returns 1 (finite, *out set), 0 (not a number),
 * -1 (NaN, inf or overflow). Hex floats are not numbers here. */
PSIMP__MAYBE_UNUSED static int psimp__io_parse_double(const char *s, size_t n, double *out)
{
    size_t i = 0, t;
    int neg = 0, inexact = 0, digits = 0, exp_neg = 0;
    uint64_t mant = 0;
    long e = 0, ex = 0;
    char buf[512];
    char *end;
    double v;
    if (n && (s[0] == '+' || s[0] == '-')) { neg = s[0] == '-'; i = 1; }
    if (psimp__io_ieq(s + i, n - i, "inf") || psimp__io_ieq(s + i, n - i, "infinity") ||
        psimp__io_ieq(s + i, n - i, "nan")) return -1;
    if (n - i >= 4 && psimp__io_ieq(s + i, 4, "nan(") && s[n - 1] == ')') return -1;
    for (; i < n && s[i] >= '0' && s[i] <= '9'; ++i, ++digits) {
        if (mant < 100000000000000000ull) mant = mant * 10u + (uint64_t)(s[i] - '0');
        else { ++e; inexact |= s[i] != '0'; }
    }
    if (i < n && s[i] == '.') {
        for (++i; i < n && s[i] >= '0' && s[i] <= '9'; ++i, ++digits) {
            if (mant < 100000000000000000ull) { mant = mant * 10u + (uint64_t)(s[i] - '0'); --e; }
            else inexact |= s[i] != '0';
        }
    }
    if (!digits) return 0;
    if (i < n && (s[i] == 'e' || s[i] == 'E')) {
        ++i;
        if (i < n && (s[i] == '+' || s[i] == '-')) { exp_neg = s[i] == '-'; ++i; }
        if (i >= n || s[i] < '0' || s[i] > '9') return 0;
        for (; i < n && s[i] >= '0' && s[i] <= '9'; ++i)
            if (ex < 100000) ex = ex * 10 + (s[i] - '0');
        e += exp_neg ? -ex : ex;
    }
    if (i != n) return 0;
    if (mant == 0 && !inexact) { *out = neg ? -0.0 : 0.0; return 1; }
    if (!inexact && mant <= ((uint64_t)1 << 53) && e >= -22 && e <= 22) {
        v = (double)mant; /* exact, then one correctly rounded operation (Clinger) */
        v = e < 0 ? v / psimp__io_pow10[-e] : v * psimp__io_pow10[e];
        *out = neg ? -v : v;
        return 1;
    }
    if (n >= sizeof(buf)) return 0; /* a valid number this long is not worth a heap copy */
    {
        const struct lconv *lc = localeconv();
        char dp = (lc && lc->decimal_point && lc->decimal_point[0]) ? lc->decimal_point[0] : '.';
        for (t = 0; t < n; ++t) buf[t] = (s[t] == '.') ? dp : s[t];
        buf[n] = '\0';
    }
    v = strtod(buf, &end);
    if (end != buf + n) return 0;
    if (!psimp__isfinite(v)) return -1;
    *out = v;
    return 1;
}

/* Parses a whole token as a decimal integer; 0 on garbage or overflow of long long. */
PSIMP__MAYBE_UNUSED static int psimp__io_parse_ll(const char *s, size_t n, long long *out)
{
    size_t i = 0;
    int neg = 0;
    unsigned long long v = 0;
    if (n && (s[0] == '+' || s[0] == '-')) { neg = s[0] == '-'; i = 1; }
    if (i >= n) return 0;
    for (; i < n; ++i) {
        if (s[i] < '0' || s[i] > '9') return 0;
        if (v > (9223372036854775807ull - 9u) / 10u) return 0;
        v = v * 10u + (unsigned long long)(s[i] - '0');
    }
    *out = neg ? -(long long)v : (long long)v;
    return 1;
}

/* ---- byte source: memory or FILE, with a sliding window ---- */
typedef struct psimp__io_src {
    const unsigned char *p; /* window */
    size_t len, pos;        /* valid bytes in the window, read position in it */
    size_t base;            /* absolute offset of p[0] */
    size_t total;           /* total size when known, else SIZE_MAX */
    int eof;
    psimp_result err;       /* OUT_OF_MEMORY or IO once a refill failed */
    size_t line;            /* text readers: 1-based line of pos */
    void *ctx;
#ifndef POLYSIMP_NO_STDIO
    FILE *f;
    unsigned char *buf;
    size_t cap;
#endif
} psimp__io_src;

/* The window of an empty source, so that s->p is never NULL (no arithmetic on NULL). */
static const unsigned char psimp__io_empty[1] = {0};

PSIMP__MAYBE_UNUSED static void psimp__io_src_memory(psimp__io_src *s, const void *data, size_t size, void *ctx)
{
    memset(s, 0, sizeof(*s));
    s->p = data ? PSIMP__CAST(const unsigned char *, data) : psimp__io_empty;
    s->len = data ? size : 0;
    s->total = s->len;
    s->eof = 1;
    s->line = 1;
    s->ctx = ctx;
}

PSIMP__MAYBE_UNUSED static size_t psimp__io_offset(const psimp__io_src *s) { return s->base + s->pos; }
/* Bytes left in the input; SIZE_MAX when unknown. */
PSIMP__MAYBE_UNUSED static size_t psimp__io_remaining(const psimp__io_src *s)
{
    return s->total == SIZE_MAX ? SIZE_MAX : s->total - psimp__io_offset(s);
}

/* Makes at least `need` bytes available from pos. Returns 1, or 0 at end of input (s->err set
 * when the cause is a failed allocation or read). */
PSIMP__MAYBE_UNUSED static int psimp__io_fill(psimp__io_src *s, size_t need)
{
    if (s->len - s->pos >= need) return 1;
#ifndef POLYSIMP_NO_STDIO
    if (s->f && !s->eof && !s->err) {
        size_t keep = s->len - s->pos;
        if (need > s->cap) {
            size_t ncap = s->cap ? s->cap : PSIMP__IO_CHUNK;
            unsigned char *nb;
            while (ncap < need) {
                if (ncap > SIZE_MAX / 2) { ncap = need; break; }
                ncap *= 2;
            }
            nb = PSIMP__CAST(unsigned char *, psimp__alloc(s->ctx, ncap));
            if (!nb) { s->err = PSIMP_ERR_OUT_OF_MEMORY; return 0; }
            if (keep) memcpy(nb, s->p + s->pos, keep);
            psimp__free(s->ctx, s->buf, s->cap);
            s->buf = nb;
            s->cap = ncap;
        } else if (keep && s->pos) {
            memmove(s->buf, s->p + s->pos, keep);
        }
        s->base += s->pos;
        s->p = s->buf;
        s->pos = 0;
        s->len = keep;
        while (s->len < s->cap) {
            size_t got = fread(s->buf + s->len, 1, s->cap - s->len, s->f);
            s->len += got;
            if (got == 0) {
                if (ferror(s->f)) s->err = PSIMP_ERR_IO;
                s->eof = 1;
                break;
            }
            if (s->len >= need) break;
        }
        return s->len - s->pos >= need;
    }
#endif
    return 0;
}

/* Next text line (without its '\n'); 0 at the end of input. Advances s->line past it. */
PSIMP__MAYBE_UNUSED static int psimp__io_next_line(psimp__io_src *s, const char **line, size_t *n)
{
    size_t scanned = 0;
    for (;;) {
        const unsigned char *start = s->p + s->pos;
        size_t avail = s->len - s->pos;
        const unsigned char *nl = avail > scanned
            ? PSIMP__CAST(const unsigned char *, memchr(start + scanned, '\n', avail - scanned)) : NULL;
        if (nl) {
            *line = PSIMP__CAST(const char *, (const void *)start);
            *n = (size_t)(nl - start);
            s->pos += *n + 1;
            return 1;
        }
        scanned = avail;
        if (!psimp__io_fill(s, avail + 1)) {
            if (s->err || s->len == s->pos) return 0;
            *line = PSIMP__CAST(const char *, (const void *)(s->p + s->pos));
            *n = s->len - s->pos;
            s->pos = s->len;
            return 1;
        }
    }
}

PSIMP__MAYBE_UNUSED static int psimp__io_is_space(int c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/* Next whitespace-separated token of a line [*p, end); stops at '#' when hash_comments. */
PSIMP__MAYBE_UNUSED static int psimp__io_line_token(const char **p, const char *end, int hash_comments,
                                const char **tok, size_t *n)
{
    const char *q = *p;
    while (q < end && psimp__io_is_space((unsigned char)*q)) ++q;
    if (q >= end || (hash_comments && *q == '#')) { *p = end; return 0; }
    *tok = q;
    while (q < end && !psimp__io_is_space((unsigned char)*q) && !(hash_comments && *q == '#')) ++q;
    *n = (size_t)(q - *tok);
    *p = q;
    return 1;
}

/* Strips a UTF-8 byte order mark at the start of the input. */
PSIMP__MAYBE_UNUSED static void psimp__io_skip_bom(psimp__io_src *s)
{
    if (psimp__io_fill(s, 3) && s->p[s->pos] == 0xEF && s->p[s->pos + 1] == 0xBB &&
        s->p[s->pos + 2] == 0xBF)
        s->pos += 3;
}

/* Shrinks a block from old_bytes to new_bytes (frees it when new_bytes is 0). */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_shrink(void *ctx, void **p, size_t old_bytes, size_t new_bytes)
{
    void *q;
    if (old_bytes == new_bytes) return PSIMP_OK;
    if (new_bytes == 0) { psimp__free(ctx, *p, old_bytes); *p = NULL; return PSIMP_OK; }
    q = psimp__realloc(ctx, *p, old_bytes, new_bytes);
    if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
    *p = q;
    return PSIMP_OK;
}

/* ---- segment text ---- */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_segments_run(psimp__io_src *s, psimp_segment2 **out, size_t *out_count,
                                           psimp_diag *diag)
{
    psimp_segment2 *segs = NULL;
    size_t count = 0, cap = 0, lineno = 0;
    psimp_result r = PSIMP_OK;
    const char *line, *p, *end, *tok = NULL;
    size_t n, tn, off0 = 0;
    psimp__io_skip_bom(s);
    for (;;) {
        double v[4];
        int k = 0;
        off0 = psimp__io_offset(s); /* diag->byte_offset: the offending number, else the line */
        if (!psimp__io_next_line(s, &line, &n)) break;
        ++lineno;
        p = line;
        end = line + n;
        while (psimp__io_line_token(&p, end, 1, &tok, &tn)) {
            double d = 0.0;
            int ok = psimp__io_parse_double(tok, tn, &d);
            if (ok == 0) {
                r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0 + (size_t)(tok - line),
                                   "segments line %z: %t is not a number", lineno, tok, tn);
                goto fail;
            }
            if (ok < 0) {
                r = psimp__io_fail(diag, PSIMP_ERR_NONFINITE, lineno, off0 + (size_t)(tok - line),
                                   "segments line %z: %t is NaN, infinite or too large", lineno, tok, tn);
                goto fail;
            }
            if (k == 4) {
                r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0 + (size_t)(tok - line),
                                   "segments line %z: more than 4 numbers (expected x0 y0 x1 y1)", lineno);
                goto fail;
            }
            v[k++] = d;
        }
        if (k == 0) continue;
        if (k != 4) {
            r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0,
                               "segments line %z: %d numbers, expected 4 (x0 y0 x1 y1)", lineno, k);
            goto fail;
        }
        r = PSIMP__GROW(s->ctx, segs, cap, count + 1);
        if (r != PSIMP_OK) goto fail;
        segs[count].x0 = v[0]; segs[count].y0 = v[1]; segs[count].x1 = v[2]; segs[count].y1 = v[3];
        ++count;
    }
    if (s->err) {
        r = psimp__io_fail(diag, s->err, lineno, off0, s->err == PSIMP_ERR_IO ? "segments: read failed" : "segments: out of memory");
        goto fail;
    }
    r = psimp__io_shrink(s->ctx, (void **)(void *)&segs, cap * sizeof(*segs), count * sizeof(*segs));
    if (r != PSIMP_OK) goto fail;
    *out = segs;
    *out_count = count;
    return PSIMP_OK;
fail:
    if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE)
        psimp__io_fail(diag, r, lineno, off0, "segments line %z: out of memory", lineno);
    psimp__free(s->ctx, segs, cap * sizeof(*segs));
    return r;
}

PSIMP_API psimp_result psimp_segments_parse_text(const char *text, size_t length, void *alloc_ctx,
                                                 psimp_segment2 **out_segments, size_t *out_count,
                                                 psimp_diag *diag)
{
    psimp__io_src s;
    psimp__io_diag_reset(diag);
    if (out_segments) *out_segments = NULL;
    if (out_count) *out_count = 0;
    if (!out_segments || !out_count || (!text && length))
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "segments: NULL argument");
    psimp__io_src_memory(&s, text, length, alloc_ctx);
    return psimp__io_segments_run(&s, out_segments, out_count, diag);
}

PSIMP_API void psimp_segments_free_array(void *alloc_ctx, psimp_segment2 *segments, size_t count)
{
    psimp__free(alloc_ctx, segments, count * sizeof(*segments));
}

#ifndef POLYSIMP_NO_STDIO
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_src_open(psimp__io_src *s, const char *path, void *ctx, psimp_diag *diag)
{
    long sz;
    memset(s, 0, sizeof(*s));
    s->line = 1;
    s->ctx = ctx;
    s->total = SIZE_MAX;
    if (!path) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL path");
    s->f = fopen(path, "rb");
    if (!s->f) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "cannot open '%s' for reading", path);
    if (fseek(s->f, 0, SEEK_END) == 0 && (sz = ftell(s->f)) >= 0 && fseek(s->f, 0, SEEK_SET) == 0)
        s->total = (size_t)sz;
    else
        clearerr(s->f);
    s->p = psimp__io_empty;
    return PSIMP_OK;
}

PSIMP__MAYBE_UNUSED static void psimp__io_src_close(psimp__io_src *s)
{
    if (s->f) fclose(s->f);
    psimp__free(s->ctx, s->buf, s->cap);
    s->f = NULL;
    s->buf = NULL;
    s->cap = 0;
}

PSIMP_API psimp_result psimp_segments_load_text(const char *path, void *alloc_ctx,
                                                psimp_segment2 **out_segments, size_t *out_count,
                                                psimp_diag *diag)
{
    psimp__io_src s;
    psimp_result r;
    psimp__io_diag_reset(diag);
    if (out_segments) *out_segments = NULL;
    if (out_count) *out_count = 0;
    if (!out_segments || !out_count)
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "segments: NULL argument");
    r = psimp__io_src_open(&s, path, alloc_ctx, diag);
    if (r == PSIMP_OK) r = psimp__io_segments_run(&s, out_segments, out_count, diag);
    psimp__io_src_close(&s);
    return r;
}

/* %.17g, with the locale's decimal point turned back into '.'. buf holds >= 32 chars. */
PSIMP__MAYBE_UNUSED static void psimp__io_fmt_double(char *buf, double v)
{
    char *q;
    const struct lconv *lc = localeconv();
    char dp = (lc && lc->decimal_point && lc->decimal_point[0]) ? lc->decimal_point[0] : '.';
    snprintf(buf, 32, "%.17g", v);
    if (dp != '.')
        for (q = buf; *q; ++q)
            if (*q == dp) *q = '.';
}

PSIMP_API psimp_result psimp_segments_save_text(const char *path, const psimp_segment2 *segments,
                                                size_t count, psimp_diag *diag)
{
    FILE *f;
    size_t i;
    int bad = 0;
    psimp__io_diag_reset(diag);
    if (!path || (!segments && count))
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "segments: NULL argument");
    for (i = 0; i < count; ++i) {
        const psimp_segment2 *g = segments + i;
        if (!psimp__isfinite(g->x0) || !psimp__isfinite(g->y0) || !psimp__isfinite(g->x1) ||
            !psimp__isfinite(g->y1))
            return psimp__io_fail(diag, PSIMP_ERR_NONFINITE, 0, i, "segment %z has a NaN or infinite coordinate", i);
    }
    f = fopen(path, "wb");
    if (!f) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "cannot open '%s' for writing", path);
    for (i = 0; i < count && !bad; ++i) {
        char a[32], b[32], c[32], d[32];
        psimp__io_fmt_double(a, segments[i].x0);
        psimp__io_fmt_double(b, segments[i].y0);
        psimp__io_fmt_double(c, segments[i].x1);
        psimp__io_fmt_double(d, segments[i].y1);
        bad = fprintf(f, "%s %s %s %s\n", a, b, c, d) < 0;
    }
    bad |= fclose(f) != 0;
    if (bad) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "write to '%s' failed", path);
    return PSIMP_OK;
}
#endif /* POLYSIMP_NO_STDIO */

/* ---- growable outputs: point and mesh builders ---- */
/* Reserves exactly `need` elements (no doubling): used once when the count is known. */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_reserve(void *ctx, void **p, size_t *cap, size_t need, size_t elem)
{
    size_t bytes;
    void *q;
    if (need <= *cap) return PSIMP_OK;
    if (!psimp__size_mul(need, elem, &bytes)) return PSIMP_ERR_TOO_LARGE;
    q = psimp__realloc(ctx, *p, *cap * elem, bytes);
    if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
    psimp__io_hint_huge(q, bytes);
    *p = q;
    *cap = need;
    return PSIMP_OK;
}
#define PSIMP__IO_RESERVE(ctx, arr, cap, need) \
    psimp__io_reserve((ctx), (void **)(void *)&(arr), &(cap), (need), sizeof(*(arr)))

typedef struct psimp__io_pts {
    void *ctx;
    size_t count, skipped;
    int want_normals, want_labels, want_class;
    double *xyz, *nrm;
    int32_t *lab;
    uint8_t *cls;
    size_t cap_xyz, cap_nrm, cap_lab, cap_cls; /* in elements of each array */
} psimp__io_pts;

/* Makes room for `need` points; exact when `exact`, else by doubling. */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_pts_room(psimp__io_pts *b, size_t need, int exact)
{
    psimp_result r;
    size_t n3;
    if (!psimp__size_mul(need, 3, &n3)) return PSIMP_ERR_TOO_LARGE;
    if (exact) {
        r = PSIMP__IO_RESERVE(b->ctx, b->xyz, b->cap_xyz, n3);
        if (r == PSIMP_OK && b->want_normals) r = PSIMP__IO_RESERVE(b->ctx, b->nrm, b->cap_nrm, n3);
        if (r == PSIMP_OK && b->want_labels) r = PSIMP__IO_RESERVE(b->ctx, b->lab, b->cap_lab, need);
        if (r == PSIMP_OK && b->want_class) r = PSIMP__IO_RESERVE(b->ctx, b->cls, b->cap_cls, need);
    } else {
        r = PSIMP__GROW(b->ctx, b->xyz, b->cap_xyz, n3);
        if (r == PSIMP_OK && b->want_normals) r = PSIMP__GROW(b->ctx, b->nrm, b->cap_nrm, n3);
        if (r == PSIMP_OK && b->want_labels) r = PSIMP__GROW(b->ctx, b->lab, b->cap_lab, need);
        if (r == PSIMP_OK && b->want_class) r = PSIMP__GROW(b->ctx, b->cls, b->cap_cls, need);
    }
    return r;
}

PSIMP__MAYBE_UNUSED static void psimp__io_pts_free(psimp__io_pts *b)
{
    psimp__free(b->ctx, b->xyz, b->cap_xyz * sizeof(double));
    psimp__free(b->ctx, b->nrm, b->cap_nrm * sizeof(double));
    psimp__free(b->ctx, b->lab, b->cap_lab * sizeof(int32_t));
    psimp__free(b->ctx, b->cls, b->cap_cls);
    b->xyz = b->nrm = NULL;
    b->lab = NULL;
    b->cls = NULL;
    b->cap_xyz = b->cap_nrm = b->cap_lab = b->cap_cls = 0;
}

/* Shrinks every array to the point count and moves them into `out`. */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_pts_finish(psimp__io_pts *b, psimp_pointcloud *out)
{
    psimp_result r;
    size_t n = b->count;
    r = psimp__io_shrink(b->ctx, (void **)(void *)&b->xyz, b->cap_xyz * sizeof(double), 3 * n * sizeof(double));
    if (r) return r;
    b->cap_xyz = 3 * n;
    if (b->want_normals) {
        r = psimp__io_shrink(b->ctx, (void **)(void *)&b->nrm, b->cap_nrm * sizeof(double), 3 * n * sizeof(double));
        if (r) return r;
        b->cap_nrm = 3 * n;
    }
    if (b->want_labels) {
        r = psimp__io_shrink(b->ctx, (void **)(void *)&b->lab, b->cap_lab * sizeof(int32_t), n * sizeof(int32_t));
        if (r) return r;
        b->cap_lab = n;
    }
    if (b->want_class) {
        r = psimp__io_shrink(b->ctx, (void **)(void *)&b->cls, b->cap_cls, n);
        if (r) return r;
        b->cap_cls = n;
    }
    memset(out, 0, sizeof(*out));
    out->count = n;
    out->xyz = b->xyz;
    out->normals = b->want_normals && n ? b->nrm : NULL;
    out->labels = b->want_labels && n ? b->lab : NULL;
    out->classification = b->want_class && n ? b->cls : NULL;
    out->alloc_ctx = b->ctx;
    memset(b, 0, sizeof(*b));
    return PSIMP_OK;
}

typedef struct psimp__io_msh {
    void *ctx;
    size_t nv, nf, ni, ng, skipped;
    double *pos;
    psimp_index *off, *idx, *fgroup;
    psimp_mesh_group *groups;
    psimp_index *ghash;     /* group name table: group index + 1, 0 = empty */
    size_t cap_pos, cap_off, cap_idx, cap_fg, cap_g, cap_gh;
    psimp_index cur_group; /* OBJ `g` in effect, PSIMP_NONE before the first */
} psimp__io_msh;

PSIMP__MAYBE_UNUSED static void psimp__io_msh_free(psimp__io_msh *m)
{
    psimp__free(m->ctx, m->pos, m->cap_pos * sizeof(double));
    psimp__free(m->ctx, m->off, m->cap_off * sizeof(psimp_index));
    psimp__free(m->ctx, m->idx, m->cap_idx * sizeof(psimp_index));
    psimp__free(m->ctx, m->fgroup, m->cap_fg * sizeof(psimp_index));
    psimp__free(m->ctx, m->groups, m->cap_g * sizeof(psimp_mesh_group));
    psimp__free(m->ctx, m->ghash, m->cap_gh * sizeof(psimp_index));
    m->pos = NULL;
    m->off = m->idx = m->fgroup = m->ghash = NULL;
    m->groups = NULL;
    m->cap_pos = m->cap_off = m->cap_idx = m->cap_fg = m->cap_g = m->cap_gh = 0;
}

/* Appends a face made of the last `k` indices pushed (idx[ni - k .. ni)). */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_msh_close_face(psimp__io_msh *m, size_t k)
{
    psimp_result r;
    if (k < 3) { m->ni -= k; m->skipped++; return PSIMP_OK; }
    if (m->ni > (size_t)0xFFFFFFFEu) return PSIMP_ERR_TOO_LARGE;
    r = PSIMP__GROW(m->ctx, m->off, m->cap_off, m->nf + 2);
    if (r) return r;
    if (m->nf == 0) m->off[0] = 0;
    if (m->ng) {
        r = PSIMP__GROW(m->ctx, m->fgroup, m->cap_fg, m->nf + 1);
        if (r) return r;
        m->fgroup[m->nf] = m->cur_group;
    }
    m->off[m->nf + 1] = (psimp_index)m->ni;
    m->nf++;
    return PSIMP_OK;
}

PSIMP__MAYBE_UNUSED static psimp_result psimp__io_msh_finish(psimp__io_msh *m, psimp_mesh *out)
{
    psimp_result r;
    if (m->nf == 0) { /* no faces: face_offsets still holds the one 0 */
        r = PSIMP__IO_RESERVE(m->ctx, m->off, m->cap_off, 1);
        if (r) return r;
        m->off[0] = 0;
    }
    r = psimp__io_shrink(m->ctx, (void **)(void *)&m->pos, m->cap_pos * sizeof(double), 3 * m->nv * sizeof(double));
    if (r) return r;
    m->cap_pos = 3 * m->nv;
    r = psimp__io_shrink(m->ctx, (void **)(void *)&m->off, m->cap_off * sizeof(psimp_index), (m->nf + 1) * sizeof(psimp_index));
    if (r) return r;
    m->cap_off = m->nf + 1;
    r = psimp__io_shrink(m->ctx, (void **)(void *)&m->idx, m->cap_idx * sizeof(psimp_index), m->ni * sizeof(psimp_index));
    if (r) return r;
    m->cap_idx = m->ni;
    if (m->ng && m->fgroup) {
        r = psimp__io_shrink(m->ctx, (void **)(void *)&m->fgroup, m->cap_fg * sizeof(psimp_index), m->nf * sizeof(psimp_index));
        if (r) return r;
        m->cap_fg = m->nf;
    }
    r = psimp__io_shrink(m->ctx, (void **)(void *)&m->groups, m->cap_g * sizeof(psimp_mesh_group), m->ng * sizeof(psimp_mesh_group));
    if (r) return r;
    m->cap_g = m->ng;
    memset(out, 0, sizeof(*out));
    out->vertex_count = m->nv;
    out->positions = m->pos;
    out->face_count = m->nf;
    out->face_offsets = m->off;
    out->face_indices = m->idx;
    out->face_group = m->fgroup;
    out->group_count = m->ng;
    out->groups = m->groups;
    out->alloc_ctx = m->ctx;
    psimp__free(m->ctx, m->ghash, m->cap_gh * sizeof(psimp_index));
    memset(m, 0, sizeof(*m));
    return PSIMP_OK;
}

static size_t psimp__io_hash(const char *s, size_t n)
{
    uint32_t h = 2166136261u; /* FNV-1a */
    size_t i;
    for (i = 0; i < n; ++i) h = (h ^ (unsigned char)s[i]) * 16777619u;
    return (size_t)h;
}

/* Slot of group name[0..n) in the open-addressing table (an empty slot when absent). */
static size_t psimp__io_msh_slot(const psimp__io_msh *m, const char *name, size_t n)
{
    size_t mask = m->cap_gh - 1, i = psimp__io_hash(name, n) & mask;
    while (m->ghash[i]) {
        const char *g = m->groups[m->ghash[i] - 1].name;
        if (strlen(g) == n && memcmp(g, name, n) == 0) break;
        i = (i + 1) & mask;
    }
    return i;
}

/* Appends a group (no lookup) and indexes it; the table stays at most half full. */
static psimp_result psimp__io_msh_add_group(psimp__io_msh *m, const char *name, size_t n)
{
    psimp_result r;
    psimp_mesh_group *g;
    if (m->ng >= (size_t)0xFFFFFFF0u) return PSIMP_ERR_TOO_LARGE;
    r = PSIMP__GROW(m->ctx, m->groups, m->cap_g, m->ng + 1);
    if (r) return r;
    if (2 * (m->ng + 1) > m->cap_gh) {
        size_t cap = m->cap_gh ? 2 * m->cap_gh : 64, k;
        psimp_index *t = PSIMP__CAST(psimp_index *, psimp__calloc_array(m->ctx, cap, sizeof(psimp_index)));
        if (!t) return PSIMP_ERR_OUT_OF_MEMORY;
        psimp__free(m->ctx, m->ghash, m->cap_gh * sizeof(psimp_index));
        m->ghash = t;
        m->cap_gh = cap;
        for (k = 0; k < m->ng; ++k)
            m->ghash[psimp__io_msh_slot(m, m->groups[k].name, strlen(m->groups[k].name))] = (psimp_index)(k + 1);
    }
    g = &m->groups[m->ng];
    memset(g, 0, sizeof(*g));
    memcpy(g->name, name, n);
    g->name[n] = '\0';
    g->kind = PSIMP_SURFACE_NONE;
    g->building = PSIMP_NONE;
    m->ghash[psimp__io_msh_slot(m, g->name, strlen(g->name))] = (psimp_index)(m->ng + 1);
    m->cur_group = (psimp_index)m->ng;
    m->ng++;
    return PSIMP_OK;
}

/* Makes the group called name[0..n) current (OBJ `g`), adding it when new. Faces read before the
 * first group go to a group "default". Names are cut to 63 bytes. */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_msh_group(psimp__io_msh *m, const char *name, size_t n)
{
    psimp_result r;
    size_t k, slot;
    if (n > sizeof(m->groups[0].name) - 1) n = sizeof(m->groups[0].name) - 1;
    if (m->ng == 0 && m->nf > 0) {
        r = PSIMP__GROW(m->ctx, m->fgroup, m->cap_fg, m->nf);
        if (r) return r;
        for (k = 0; k < m->nf; ++k) m->fgroup[k] = 0;
        r = psimp__io_msh_add_group(m, "default", 7);
        if (r) return r;
    }
    if (m->ng) {
        slot = psimp__io_msh_slot(m, name, n);
        if (m->ghash[slot]) { m->cur_group = m->ghash[slot] - 1; return PSIMP_OK; }
    }
    return psimp__io_msh_add_group(m, name, n);
}

/* ---- PLY ---- */
enum { PSIMP__IO_I8, PSIMP__IO_U8, PSIMP__IO_I16, PSIMP__IO_U16, PSIMP__IO_I32, PSIMP__IO_U32,
       PSIMP__IO_F32, PSIMP__IO_F64 };
static const unsigned char psimp__io_type_size[8] = {1, 1, 2, 2, 4, 4, 4, 8};
static const char *const psimp__io_type_names[16] = {
    "char", "int8", "uchar", "uint8", "short", "int16", "ushort", "uint16",
    "int", "int32", "uint", "uint32", "float", "float32", "double", "float64"};
enum { PSIMP__IO_ASCII = 0, PSIMP__IO_LE = 1, PSIMP__IO_BE = 2 };

typedef struct psimp__io_ply_prop {
    char name[64];   /* truncated names (>= 64 chars) never match: name_ok = 0 */
    int name_ok, type, is_list, count_type;
} psimp__io_ply_prop;
typedef struct psimp__io_ply_elem {
    char name[64];
    size_t count, first, nprops;
} psimp__io_ply_elem;
typedef struct psimp__io_ply {
    int format, swap;
    psimp__io_ply_elem *elems;
    psimp__io_ply_prop *props;
    size_t nelem, nprop, cap_elem, cap_prop;
    double *list;    /* scratch for one list property */
    size_t cap_list, nlist;
} psimp__io_ply;

PSIMP__MAYBE_UNUSED static int psimp__io_host_le(void)
{
    const uint16_t one = 1;
    unsigned char b;
    memcpy(&b, &one, 1);
    return b == 1;
}

static int psimp__io_ply_type(const char *t, size_t n)
{
    int i;
    for (i = 0; i < 16; ++i)
        if (strlen(psimp__io_type_names[i]) == n && memcmp(psimp__io_type_names[i], t, n) == 0) return i / 2;
    return -1;
}

static void psimp__io_copy_name(char *dst, int *ok, const char *src, size_t n)
{
    if (n > 63) { n = 63; if (ok) *ok = 0; } else if (ok) *ok = 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

static int psimp__io_tok_is(const char *t, size_t n, const char *w)
{
    return strlen(w) == n && memcmp(t, w, n) == 0;
}

/* One header line (after "ply"): format / comment / obj_info / element / property / end_header.
 * Sets *end at end_header. */
static psimp_result psimp__io_ply_header_line(psimp__io_ply *h, void *ctx, const char *line, size_t n,
                                              size_t lineno, int *at_end, psimp_diag *diag)
{
    const char *p = line, *end = line + n, *t[6];
    size_t tn[6], k = 0;
    while (k < 6 && psimp__io_line_token(&p, end, 0, &t[k], &tn[k])) ++k;
    if (k == 0) return PSIMP_OK;
    if (psimp__io_tok_is(t[0], tn[0], "comment") || psimp__io_tok_is(t[0], tn[0], "obj_info")) return PSIMP_OK;
    if (psimp__io_tok_is(t[0], tn[0], "end_header")) { *at_end = 1; return PSIMP_OK; }
    if (psimp__io_tok_is(t[0], tn[0], "format")) {
        if (k < 2) return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: format without a value", lineno);
        if (psimp__io_tok_is(t[1], tn[1], "ascii")) h->format = PSIMP__IO_ASCII;
        else if (psimp__io_tok_is(t[1], tn[1], "binary_little_endian")) h->format = PSIMP__IO_LE;
        else if (psimp__io_tok_is(t[1], tn[1], "binary_big_endian")) h->format = PSIMP__IO_BE;
        else return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, lineno, 0, "PLY line %z: unknown format %t", lineno, t[1], tn[1]);
        return PSIMP_OK;
    }
    if (psimp__io_tok_is(t[0], tn[0], "element")) {
        long long c = -1;
        psimp_result r;
        if (k != 3 || !psimp__io_parse_ll(t[2], tn[2], &c) || c < 0)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: expected 'element NAME COUNT'", lineno);
        if ((unsigned long long)c > (unsigned long long)SIZE_MAX)
            return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, lineno, 0, "PLY line %z: element count too large", lineno);
        r = PSIMP__GROW(ctx, h->elems, h->cap_elem, h->nelem + 1);
        if (r) return r;
        psimp__io_copy_name(h->elems[h->nelem].name, NULL, t[1], tn[1]);
        h->elems[h->nelem].count = (size_t)c;
        h->elems[h->nelem].first = h->nprop;
        h->elems[h->nelem].nprops = 0;
        h->nelem++;
        return PSIMP_OK;
    }
    if (psimp__io_tok_is(t[0], tn[0], "property")) {
        psimp__io_ply_prop *pr;
        int list = k >= 2 && psimp__io_tok_is(t[1], tn[1], "list");
        size_t ti = list ? 3 : 1, ni = list ? 4 : 2;
        psimp_result r;
        if (h->nelem == 0)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: property before any element", lineno);
        if (k != ni + 1)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0,
                                       list ? "PLY line %z: expected 'property list COUNT_TYPE ITEM_TYPE NAME'"
                                            : "PLY line %z: expected 'property TYPE NAME'", lineno);
        r = PSIMP__GROW(ctx, h->props, h->cap_prop, h->nprop + 1);
        if (r) return r;
        pr = &h->props[h->nprop];
        pr->is_list = list;
        pr->type = psimp__io_ply_type(t[ti], tn[ti]);
        pr->count_type = list ? psimp__io_ply_type(t[2], tn[2]) : 0;
        psimp__io_copy_name(pr->name, &pr->name_ok, t[ni], tn[ni]);
        if (pr->type < 0)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: property %t has unknown type %t",
                                       lineno, t[ni], tn[ni], t[ti], tn[ti]);
        if (list && (pr->count_type < 0 || pr->count_type >= PSIMP__IO_F32))
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: list %t has bad count type %t",
                                       lineno, t[ni], tn[ni], t[2], tn[2]);
        h->nprop++;
        h->elems[h->nelem - 1].nprops++;
        return PSIMP_OK;
    }
    return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: unknown header keyword %t", lineno, t[0], tn[0]);
}

static psimp_result psimp__io_ply_header(psimp__io_src *s, psimp__io_ply *h, psimp_diag *diag)
{
    const char *line, *p;
    size_t n, tn, lineno = 1;
    const char *t;
    int got_format = 0, end = 0;
    psimp_result r;
    if (!psimp__io_next_line(s, &line, &n))
        return s->err ? s->err : psimp__io_fail(diag, PSIMP_ERR_PARSE, 1, 0, "PLY: empty file");
    p = line;
    if (!psimp__io_line_token(&p, line + n, 0, &t, &tn) || !psimp__io_tok_is(t, tn, "ply") ||
        psimp__io_line_token(&p, line + n, 0, &t, &tn))
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 1, 0, "PLY line 1: not a PLY file (no 'ply' magic)");
    for (;;) {
        if (!psimp__io_next_line(s, &line, &n)) {
            if (s->err) return psimp__io_fail(diag, s->err, lineno, 0, "PLY: reading the header failed");
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, psimp__io_offset(s), "PLY line %z: file ends before end_header", lineno);
        }
        ++lineno;
        p = line;
        if (psimp__io_line_token(&p, line + n, 0, &t, &tn) && psimp__io_tok_is(t, tn, "format")) got_format = 1;
        r = psimp__io_ply_header_line(h, s->ctx, line, n, lineno, &end, diag);
        if (r != PSIMP_OK) {
            if (r == PSIMP_ERR_OUT_OF_MEMORY)
                psimp__io_fail(diag, r, lineno, 0, "PLY line %z: out of memory", lineno);
            return r;
        }
        if (end) break;
    }
    if (!got_format) return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY: no format line in the header");
    h->swap = h->format != PSIMP__IO_ASCII && ((h->format == PSIMP__IO_LE) != psimp__io_host_le());
    s->line = lineno + 1;
    return PSIMP_OK;
}

/* Loads a binary scalar of `type` at p (swapping bytes when asked) as a double. */
static double psimp__io_bin_value(const unsigned char *p, int type, int swap)
{
    unsigned char b[8];
    size_t n = psimp__io_type_size[type], i;
    if (swap) for (i = 0; i < n; ++i) b[i] = p[n - 1 - i];
    else memcpy(b, p, n);
    switch (type) {
    case PSIMP__IO_I8: { int8_t v; memcpy(&v, b, 1); return (double)v; }
    case PSIMP__IO_U8: return (double)b[0];
    case PSIMP__IO_I16: { int16_t v; memcpy(&v, b, 2); return (double)v; }
    case PSIMP__IO_U16: { uint16_t v; memcpy(&v, b, 2); return (double)v; }
    case PSIMP__IO_I32: { int32_t v; memcpy(&v, b, 4); return (double)v; }
    case PSIMP__IO_U32: { uint32_t v; memcpy(&v, b, 4); return (double)v; }
    case PSIMP__IO_F32: { float v; memcpy(&v, b, 4); return (double)v; }
    default: { double v; memcpy(&v, b, 8); return v; }
    }
}

/* Next whitespace-separated token of an ASCII body (may cross lines; s->line counts them). */
static int psimp__io_token(psimp__io_src *s, const char **tok, size_t *n)
{
    size_t k;
    for (;;) {
        while (s->pos < s->len) {
            unsigned char c = s->p[s->pos];
            if (c == '\n') s->line++;
            else if (!psimp__io_is_space(c)) goto found;
            s->pos++;
        }
        if (!psimp__io_fill(s, 1)) return 0;
    }
found:
    k = 0;
    for (;;) {
        while (s->pos + k < s->len && s->p[s->pos + k] != '\n' && !psimp__io_is_space(s->p[s->pos + k])) ++k;
        if (s->pos + k < s->len) break;
        if (!psimp__io_fill(s, k + 1)) break;
    }
    if (s->err) return 0;
    *tok = PSIMP__CAST(const char *, (const void *)(s->p + s->pos));
    *n = k;
    s->pos += k;
    return 1;
}

/* Reads one value of `type` (ASCII token or binary). Non-finite values come back as NaN. */
static psimp_result psimp__io_ply_value(psimp__io_src *s, const psimp__io_ply *h, int type,
                                        double *v, psimp_diag *diag)
{
    if (h->format == PSIMP__IO_ASCII) {
        const char *t;
        size_t n;
        int ok;
        if (!psimp__io_token(s, &t, &n)) {
            if (s->err) return psimp__io_fail(diag, s->err, s->line, psimp__io_offset(s), "PLY: read failed");
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, s->line, psimp__io_offset(s), "PLY line %z: file ends inside the data", s->line);
        }
        ok = psimp__io_parse_double(t, n, v);
        if (ok == 0) return psimp__io_fail(diag, PSIMP_ERR_PARSE, s->line, psimp__io_offset(s), "PLY line %z: %t is not a number", s->line, t, n);
        if (ok < 0) *v = (double)NAN;
        return PSIMP_OK;
    }
    if (!psimp__io_fill(s, psimp__io_type_size[type])) {
        if (s->err) return psimp__io_fail(diag, s->err, 0, psimp__io_offset(s), "PLY: read failed");
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, psimp__io_offset(s), "PLY byte %z: file ends inside the data (truncated)", psimp__io_offset(s));
    }
    *v = psimp__io_bin_value(s->p + s->pos, type, h->swap);
    s->pos += psimp__io_type_size[type];
    if (!psimp__isfinite(*v)) *v = (double)NAN;
    return PSIMP_OK;
}

/* Reads one row of element e: scalar property j goes to vals[slot[j]] when slot[j] >= 0; the
 * items of list property `keep_list` go to h->list (h->nlist); other lists are skipped. */
static psimp_result psimp__io_ply_row(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e,
                                      const int *slot, size_t keep_list, double *vals, psimp_diag *diag)
{
    size_t j, i;
    psimp_result r;
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        double v, lim;
        size_t cnt, isz;
        r = psimp__io_ply_value(s, h, pr->is_list ? pr->count_type : pr->type, &v, diag);
        if (r) return r;
        if (!pr->is_list) {
            if (slot && slot[j] >= 0) vals[slot[j]] = v;
            continue;
        }
        isz = h->format == PSIMP__IO_ASCII ? 1 : psimp__io_type_size[pr->type];
        lim = (double)(psimp__io_remaining(s) / isz);
        if (!(v >= 0.0 && v <= lim) || v != (double)(size_t)v)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, h->format == PSIMP__IO_ASCII ? s->line : 0, psimp__io_offset(s),
                                  "PLY line %z / byte %z: bad list count (negative, fractional or more than the file holds)",
                                  s->line, psimp__io_offset(s));
        cnt = (size_t)v;
        if (j == keep_list) { /* grown as items arrive: a lying count cannot reserve memory */
            h->nlist = 0;
        }
        if (h->format != PSIMP__IO_ASCII && j != keep_list) { /* skip the items in one go */
            size_t bytes = cnt * isz;
            while (bytes) {
                size_t a;
                if (!psimp__io_fill(s, 1))
                    return psimp__io_fail(diag, s->err ? s->err : PSIMP_ERR_PARSE, 0, psimp__io_offset(s),
                                          "PLY byte %z: file ends inside a list (truncated)", psimp__io_offset(s));
                a = s->len - s->pos;
                if (a > bytes) a = bytes;
                s->pos += a;
                bytes -= a;
            }
            continue;
        }
        for (i = 0; i < cnt; ++i) {
            r = psimp__io_ply_value(s, h, pr->type, &v, diag);
            if (r) return r;
            if (j == keep_list) {
                r = PSIMP__GROW(s->ctx, h->list, h->cap_list, i + 1);
                if (r) return r;
                h->list[i] = v;
                h->nlist = i + 1;
            }
        }
    }
    return PSIMP_OK;
}

static size_t psimp__io_ply_minrow(const psimp__io_ply *h, const psimp__io_ply_elem *e, int *fixed)
{
    size_t j, n = 0;
    *fixed = h->format != PSIMP__IO_ASCII;
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        if (h->format == PSIMP__IO_ASCII) n += 2;
        else if (pr->is_list) { n += psimp__io_type_size[pr->count_type]; *fixed = 0; }
        else n += psimp__io_type_size[pr->type];
    }
    return n;
}

static psimp_result psimp__io_ply_truncated(psimp__io_src *s, const psimp__io_ply *h,
                                            const psimp__io_ply_elem *e, size_t row, psimp_diag *diag)
{
    if (s->err) return psimp__io_fail(diag, s->err, 0, psimp__io_offset(s), "PLY: read failed");
    return psimp__io_fail(diag, PSIMP_ERR_PARSE, h->format == PSIMP__IO_ASCII ? s->line : 0, psimp__io_offset(s),
                          "PLY byte %z: file ends in element '%s' at row %z of %z (truncated)",
                          psimp__io_offset(s), e->name, row, e->count);
}

/* Skips every row of an element we do not read. */
static psimp_result psimp__io_ply_skip(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e, psimp_diag *diag)
{
    int fixed;
    size_t row = psimp__io_ply_minrow(h, e, &fixed), i;
    psimp_result r;
    if (e->nprops == 0) return PSIMP_OK;
    if (fixed) {
        size_t bytes;
        if (!psimp__size_mul(e->count, row, &bytes)) /* only possible when the size is unknown */
            return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, 0, psimp__io_offset(s), "PLY: element '%s' is too large", e->name);
        while (bytes) {
            size_t a;
            if (!psimp__io_fill(s, 1)) return psimp__io_ply_truncated(s, h, e, e->count - bytes / row, diag);
            a = s->len - s->pos;
            if (a > bytes) a = bytes;
            s->pos += a;
            bytes -= a;
        }
        return PSIMP_OK;
    }
    for (i = 0; i < e->count; ++i) {
        r = psimp__io_ply_row(s, h, e, NULL, (size_t)-1, NULL, diag);
        if (r) return r;
    }
    return PSIMP_OK;
}

/* Slots of the vertex values we read: x y z nx ny nz label. */
enum { PSIMP__IO_SX, PSIMP__IO_SY, PSIMP__IO_SZ, PSIMP__IO_SNX, PSIMP__IO_SNY, PSIMP__IO_SNZ,
       PSIMP__IO_SLAB, PSIMP__IO_NSLOT };

/* Adds one point (skips it when a coordinate is not finite). v: the 7 slots. */
static psimp_result psimp__io_pts_push(psimp__io_pts *b, const double *v, size_t row, psimp_diag *diag)
{
    double *q;
    if (!psimp__isfinite(v[0]) || !psimp__isfinite(v[1]) || !psimp__isfinite(v[2])) { b->skipped++; return PSIMP_OK; }
    if (b->count >= b->cap_xyz / 3) {
        psimp_result r = psimp__io_pts_room(b, b->count + 1, 0);
        if (r) return r;
    }
    q = b->xyz + 3 * b->count;
    q[0] = v[0]; q[1] = v[1]; q[2] = v[2];
    if (b->want_normals) { q = b->nrm + 3 * b->count; q[0] = v[3]; q[1] = v[4]; q[2] = v[5]; }
    if (b->want_labels) {
        if (!(v[PSIMP__IO_SLAB] >= -2147483648.0 && v[PSIMP__IO_SLAB] <= 2147483647.0))
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, row, "PLY: label of vertex %z does not fit a 32-bit int", row);
        b->lab[b->count] = (int32_t)v[PSIMP__IO_SLAB];
    }
    b->count++;
    return PSIMP_OK;
}

/* Tight loops for the common binary layouts: float or double x y z first, host byte order. */
static size_t psimp__io_fast_f32(const unsigned char *p, size_t rows, size_t stride, double *out)
{
    size_t i, n = 0;
    for (i = 0; i < rows; ++i, p += stride) {
        float f[3];
        double x, y, z;
        memcpy(f, p, sizeof(f));
        x = (double)f[0]; y = (double)f[1]; z = (double)f[2];
        out[3 * n] = x; out[3 * n + 1] = y; out[3 * n + 2] = z;
        n += (size_t)((x - x == 0.0) & (y - y == 0.0) & (z - z == 0.0));
    }
    return n;
}
static size_t psimp__io_fast_f64(const unsigned char *p, size_t rows, size_t stride, double *out)
{
    size_t i, n = 0;
    for (i = 0; i < rows; ++i, p += stride) {
        double d[3];
        memcpy(d, p, sizeof(d));
        out[3 * n] = d[0]; out[3 * n + 1] = d[1]; out[3 * n + 2] = d[2];
        n += (size_t)((d[0] - d[0] == 0.0) & (d[1] - d[1] == 0.0) & (d[2] - d[2] == 0.0));
    }
    return n;
}

/* Host-order float x y z (and nx ny nz) at any offsets, with an optional small-integer label:
 * the layout of most binary PLY point clouds with normals. Returns the rows kept. */
static size_t psimp__io_fast_f32_any(const unsigned char *p, size_t rows, size_t stride, const size_t *off,
                                     int normals, int lab_type, psimp__io_pts *b)
{
    size_t i, n = b->count;
    for (i = 0; i < rows; ++i, p += stride) {
        float f[6];
        double x, y, z;
        memcpy(&f[0], p + off[0], 4); memcpy(&f[1], p + off[1], 4); memcpy(&f[2], p + off[2], 4);
        x = (double)f[0]; y = (double)f[1]; z = (double)f[2];
        b->xyz[3 * n] = x; b->xyz[3 * n + 1] = y; b->xyz[3 * n + 2] = z;
        if (normals) {
            memcpy(&f[3], p + off[3], 4); memcpy(&f[4], p + off[4], 4); memcpy(&f[5], p + off[5], 4);
            b->nrm[3 * n] = (double)f[3]; b->nrm[3 * n + 1] = (double)f[4]; b->nrm[3 * n + 2] = (double)f[5];
        }
        if (lab_type >= 0) {
            const unsigned char *q = p + off[PSIMP__IO_SLAB];
            int32_t v;
            switch (lab_type) {
            case PSIMP__IO_I8: { int8_t t; memcpy(&t, q, 1); v = t; break; }
            case PSIMP__IO_U8: v = q[0]; break;
            case PSIMP__IO_I16: { int16_t t; memcpy(&t, q, 2); v = t; break; }
            case PSIMP__IO_U16: { uint16_t t; memcpy(&t, q, 2); v = t; break; }
            default: memcpy(&v, q, 4); break;
            }
            b->lab[n] = v;
        }
        n += (size_t)((x - x == 0.0) & (y - y == 0.0) & (z - z == 0.0));
    }
    rows = n - b->count;
    b->count = n;
    return rows;
}

/* Binary vertices with fixed-size rows, in window-sized batches. */
static psimp_result psimp__io_ply_vert_fixed(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e,
                                             const int *slot, psimp__io_pts *b, psimp__io_msh *m, psimp_diag *diag)
{
    size_t off[PSIMP__IO_NSLOT], typ[PSIMP__IO_NSLOT], row = 0, j, done = 0, nslot = 3;
    int fast = 0;
    psimp_result r;
    for (j = 0; j < PSIMP__IO_NSLOT; ++j) { off[j] = 0; typ[j] = PSIMP__IO_U8; } /* unused slots: 1 byte, in the row */
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        if (slot[j] >= 0) { off[slot[j]] = row; typ[slot[j]] = (size_t)pr->type; }
        row += psimp__io_type_size[pr->type];
    }
    if (b && b->want_normals) nslot = 6;
    if (b && b->want_labels) nslot = 7;
    if (!h->swap && nslot == 3 && typ[0] == PSIMP__IO_F32 && typ[1] == PSIMP__IO_F32 && typ[2] == PSIMP__IO_F32 &&
        off[0] == 0 && off[1] == 4 && off[2] == 8) fast = 1;
    if (!h->swap && nslot == 3 && typ[0] == PSIMP__IO_F64 && typ[1] == PSIMP__IO_F64 && typ[2] == PSIMP__IO_F64 &&
        off[0] == 0 && off[1] == 8 && off[2] == 16) fast = 2;
    if (!fast && !h->swap && b) {
        fast = 3;
        for (j = 0; j < (nslot == 7 ? 6u : (size_t)nslot); ++j)
            if (typ[j] != PSIMP__IO_F32 && (j < 3 || b->want_normals)) fast = 0;
        if (nslot == 7 && typ[PSIMP__IO_SLAB] > PSIMP__IO_I32) fast = 0;
        if (nslot == 7 && typ[PSIMP__IO_SLAB] == PSIMP__IO_U32) fast = 0; /* may not fit int32 */
    }
    while (done < e->count) {
        size_t rows, i;
        const unsigned char *p;
        if (!psimp__io_fill(s, row)) return psimp__io_ply_truncated(s, h, e, done, diag);
        rows = (s->len - s->pos) / row;
        if (rows > e->count - done) rows = e->count - done;
        p = s->p + s->pos;
        if (b && fast) {
            size_t kept;
            r = psimp__io_pts_room(b, b->count + rows, 0);
            if (r) return r;
            if (fast == 3) {
                kept = psimp__io_fast_f32_any(p, rows, row, off, b->want_normals, nslot == 7 ? (int)typ[PSIMP__IO_SLAB] : -1, b);
            } else {
                kept = fast == 1 ? psimp__io_fast_f32(p, rows, row, b->xyz + 3 * b->count)
                                 : psimp__io_fast_f64(p, rows, row, b->xyz + 3 * b->count);
                b->count += kept;
            }
            b->skipped += rows - kept;
        } else if (b) {
            for (i = 0; i < rows; ++i, p += row) {
                double v[PSIMP__IO_NSLOT];
                for (j = 0; j < nslot; ++j) v[j] = psimp__io_bin_value(p + off[j], (int)typ[j], h->swap);
                r = psimp__io_pts_push(b, v, done + i, diag);
                if (r) return r;
            }
        } else {
            r = PSIMP__GROW(m->ctx, m->pos, m->cap_pos, 3 * (m->nv + rows));
            if (r) return r;
            for (i = 0; i < rows; ++i, p += row) {
                double *q = m->pos + 3 * m->nv;
                for (j = 0; j < 3; ++j) q[j] = psimp__io_bin_value(p + off[j], (int)typ[j], h->swap);
                if (!psimp__isfinite(q[0]) || !psimp__isfinite(q[1]) || !psimp__isfinite(q[2]))
                    return psimp__io_fail(diag, PSIMP_ERR_NONFINITE, 0, psimp__io_offset(s) + i * row,
                                          "PLY byte %z: vertex %z has a NaN or infinite coordinate",
                                          psimp__io_offset(s) + i * row, done + i);
                m->nv++;
            }
        }
        s->pos += rows * row;
        done += rows;
    }
    return PSIMP_OK;
}

static psimp_result psimp__io_ply_vertices(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e,
                                           const char *label, psimp__io_pts *b, psimp__io_msh *m, psimp_diag *diag)
{
    static const char *const names[6] = {"x", "y", "z", "nx", "ny", "nz"};
    int slot[64], *sl = slot, found[PSIMP__IO_NSLOT], fixed;
    size_t j, k, i, reserve;
    psimp_result r = PSIMP_OK;
    double v[PSIMP__IO_NSLOT];
    if (e->nprops > 64) {
        sl = PSIMP__CAST(int *, psimp__alloc_array(s->ctx, e->nprops, sizeof(int)));
        if (!sl) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (k = 0; k < PSIMP__IO_NSLOT; ++k) found[k] = 0;
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        sl[j] = -1;
        if (!pr->name_ok) continue;
        for (k = 0; k < 6; ++k) if (!strcmp(pr->name, names[k]) && !found[k]) break;
        if (k == 6 && !(label && b && !strcmp(pr->name, label) && !found[PSIMP__IO_SLAB])) continue;
        if (pr->is_list) {
            r = psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 0, "PLY: vertex property '%s' is a list", pr->name);
            goto done;
        }
        sl[j] = (int)k;
        found[k] = 1;
    }
    if (!found[0] || !found[1] || !found[2]) {
        r = psimp__io_fail(diag, PSIMP_ERR_NOT_FOUND, 0, 0, "PLY: element vertex lacks x, y or z");
        goto done;
    }
    if (label && b && !found[PSIMP__IO_SLAB]) {
        r = psimp__io_fail(diag, PSIMP_ERR_NOT_FOUND, 0, 0, "PLY: no vertex property '%s' (asked as label)", label);
        goto done;
    }
    if (!(found[3] && found[4] && found[5]))
        for (j = 0; j < e->nprops; ++j) if (sl[j] >= 3 && sl[j] <= 5) sl[j] = -1;
    reserve = psimp__io_remaining(s) == SIZE_MAX && e->count > 65536 ? 65536 : e->count;
    if (b) {
        b->want_normals = found[3] && found[4] && found[5];
        b->want_labels = label != NULL;
        r = psimp__io_pts_room(b, reserve, 1);
    } else {
        if (e->count > (size_t)0xFFFFFFFEu) { r = psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, 0, 0, "PLY: too many vertices for 32-bit indices"); goto done; }
        r = PSIMP__IO_RESERVE(m->ctx, m->pos, m->cap_pos, 3 * reserve);
    }
    if (r) goto done;
    psimp__io_ply_minrow(h, e, &fixed);
    if (fixed) { r = psimp__io_ply_vert_fixed(s, h, e, sl, b, m, diag); goto done; }
    for (k = 0; k < PSIMP__IO_NSLOT; ++k) v[k] = 0.0;
    for (i = 0; i < e->count && r == PSIMP_OK; ++i) {
        r = psimp__io_ply_row(s, h, e, sl, (size_t)-1, v, diag);
        if (r) break;
        if (b) { r = psimp__io_pts_push(b, v, i, diag); continue; }
        if (!psimp__isfinite(v[0]) || !psimp__isfinite(v[1]) || !psimp__isfinite(v[2])) {
            r = psimp__io_fail(diag, PSIMP_ERR_NONFINITE, s->line, psimp__io_offset(s),
                               "PLY line %z: vertex %z has a NaN or infinite coordinate", s->line, i);
            break;
        }
        r = PSIMP__GROW(m->ctx, m->pos, m->cap_pos, 3 * (m->nv + 1));
        if (r) break;
        memcpy(m->pos + 3 * m->nv, v, 3 * sizeof(double));
        m->nv++;
    }
done:
    if (sl != slot) psimp__free(s->ctx, sl, e->nprops * sizeof(int));
    return r;
}

static psimp_result psimp__io_ply_faces(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e,
                                        size_t nverts, psimp__io_msh *m, psimp_diag *diag)
{
    size_t j, keep = (size_t)-1, i, k;
    psimp_result r;
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        if (pr->is_list && (!strcmp(pr->name, "vertex_indices") || !strcmp(pr->name, "vertex_index"))) { keep = j; break; }
    }
    if (keep == (size_t)-1)
        return psimp__io_fail(diag, PSIMP_ERR_NOT_FOUND, 0, 0, "PLY: element face has no list vertex_indices");
    for (i = 0; i < e->count; ++i) {
        h->nlist = 0;
        r = psimp__io_ply_row(s, h, e, NULL, keep, NULL, diag);
        if (r) return r;
        r = PSIMP__GROW(m->ctx, m->idx, m->cap_idx, m->ni + h->nlist);
        if (r) return r;
        for (k = 0; k < h->nlist; ++k) {
            double v = h->list[k];
            if (!(v >= 0.0 && v < (double)nverts) || v != (double)(size_t)v)
                return psimp__io_fail(diag, PSIMP_ERR_PARSE, h->format == PSIMP__IO_ASCII ? s->line : 0, psimp__io_offset(s),
                                      "PLY line %z / byte %z: face %z has a vertex index out of range (vertex count %z)",
                                      s->line, psimp__io_offset(s), i, nverts);
            m->idx[m->ni++] = (psimp_index)v;
        }
        r = psimp__io_msh_close_face(m, h->nlist);
        if (r) return r;
    }
    return PSIMP_OK;
}

/* Reads a PLY into a point builder (b) or a mesh builder (m). */
static psimp_result psimp__io_ply_read(psimp__io_src *s, const char *label, psimp__io_pts *b,
                                       psimp__io_msh *m, psimp_diag *diag)
{
    psimp__io_ply h;
    size_t vi = (size_t)-1, fi = (size_t)-1, i;
    int got_v = 0, got_f = 0;
    psimp_result r;
    memset(&h, 0, sizeof(h));
    r = psimp__io_ply_header(s, &h, diag);
    if (r) goto done;
    for (i = 0; i < h.nelem; ++i) {
        if (vi == (size_t)-1 && !strcmp(h.elems[i].name, "vertex")) vi = i;
        if (fi == (size_t)-1 && !strcmp(h.elems[i].name, "face")) fi = i;
    }
    if (vi == (size_t)-1) { r = psimp__io_fail(diag, PSIMP_ERR_NOT_FOUND, 0, 0, "PLY: no vertex element"); goto done; }
    if (!m || fi == (size_t)-1) got_f = 1;
    for (i = 0; i < h.nelem && !(got_v && got_f); ++i) {
        const psimp__io_ply_elem *e = &h.elems[i];
        int fixed;
        size_t minrow = psimp__io_ply_minrow(&h, e, &fixed), rem = psimp__io_remaining(s);
        if (minrow && rem != SIZE_MAX &&
            e->count > (h.format == PSIMP__IO_ASCII ? (rem / minrow) + 1 : rem / minrow)) {
            r = psimp__io_fail(diag, PSIMP_ERR_PARSE, h.format == PSIMP__IO_ASCII ? s->line : 0, psimp__io_offset(s),
                               "PLY: element '%s' claims %z rows but the %z bytes left hold at most %z (truncated or lying header)",
                               e->name, e->count, rem, rem / minrow + (h.format == PSIMP__IO_ASCII));
            goto done;
        }
        if (i == vi) { r = psimp__io_ply_vertices(s, &h, e, label, b, m, diag); got_v = 1; }
        else if (m && i == fi) { r = psimp__io_ply_faces(s, &h, e, h.elems[vi].count, m, diag); got_f = 1; }
        else r = psimp__io_ply_skip(s, &h, e, diag);
        if (r) goto done;
    }
done:
    if ((r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE) && diag && !diag->message[0])
        psimp__io_fail(diag, r, 0, psimp__io_offset(s), "PLY: out of memory at byte %z", psimp__io_offset(s));
    psimp__free(s->ctx, h.elems, h.cap_elem * sizeof(*h.elems));
    psimp__free(s->ctx, h.props, h.cap_prop * sizeof(*h.props));
    psimp__free(s->ctx, h.list, h.cap_list * sizeof(double));
    return r;
}

/* ---- OBJ ---- */
static psimp_result psimp__io_obj_vertex(psimp__io_pts *b, psimp__io_msh *m, const char *p, const char *end,
                                         size_t lineno, size_t off, psimp_diag *diag)
{
    double v[PSIMP__IO_NSLOT];
    const char *t;
    size_t tn, k;
    int nonfinite = 0;
    psimp_result r;
    for (k = 0; k < 3; ++k) {
        int ok;
        if (!psimp__io_line_token(&p, end, 1, &t, &tn))
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off, "OBJ line %z: 'v' needs 3 coordinates", lineno);
        ok = psimp__io_parse_double(t, tn, &v[k]);
        if (ok == 0) return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off, "OBJ line %z: %t is not a number", lineno, t, tn);
        if (ok < 0) { nonfinite = 1; v[k] = (double)NAN; }
    }
    if (b) { v[3] = v[4] = v[5] = v[6] = 0.0; return psimp__io_pts_push(b, v, lineno, diag); }
    if (nonfinite)
        return psimp__io_fail(diag, PSIMP_ERR_NONFINITE, lineno, off, "OBJ line %z: NaN or infinite vertex coordinate", lineno);
    if (m->nv >= (size_t)0xFFFFFFFEu) return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, lineno, off, "OBJ line %z: too many vertices", lineno);
    r = PSIMP__GROW(m->ctx, m->pos, m->cap_pos, 3 * (m->nv + 1));
    if (r) return r;
    memcpy(m->pos + 3 * m->nv, v, 3 * sizeof(double));
    m->nv++;
    return PSIMP_OK;
}

static psimp_result psimp__io_obj_face(psimp__io_msh *m, const char *p, const char *end, size_t lineno,
                                       size_t off, psimp_diag *diag)
{
    const char *t;
    size_t tn, k = 0, j;
    psimp_result r;
    while (psimp__io_line_token(&p, end, 1, &t, &tn)) {
        long long ix = 0;
        for (j = 0; j < tn && t[j] != '/'; ++j) {}
        if (!psimp__io_parse_ll(t, j, &ix) || ix == 0)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off, "OBJ line %z: bad face index %t", lineno, t, tn);
        if (ix < 0) ix += (long long)m->nv;
        else ix -= 1;
        if (ix < 0 || ix >= (long long)m->nv) {
            m->ni -= k;
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off, "OBJ line %z: face index %t out of range (%z vertices so far)",
                                  lineno, t, tn, m->nv);
        }
        r = PSIMP__GROW(m->ctx, m->idx, m->cap_idx, m->ni + 1);
        if (r) return r;
        m->idx[m->ni++] = (psimp_index)ix;
        ++k;
    }
    return psimp__io_msh_close_face(m, k);
}

static psimp_result psimp__io_obj_read(psimp__io_src *s, psimp__io_pts *b, psimp__io_msh *m, psimp_diag *diag)
{
    const char *line, *p, *end, *t;
    size_t n, tn, lineno = 0;
    psimp_result r = PSIMP_OK;
    size_t off0;
    psimp__io_skip_bom(s);
    while (r == PSIMP_OK) {
        off0 = psimp__io_offset(s); /* diag->byte_offset: start of the line */
        if (!psimp__io_next_line(s, &line, &n)) break;
        ++lineno;
        p = line;
        end = line + n;
        if (!psimp__io_line_token(&p, end, 1, &t, &tn)) continue;
        if (tn == 1 && t[0] == 'v') r = psimp__io_obj_vertex(b, m, p, end, lineno, off0, diag);
        else if (m && tn == 1 && t[0] == 'f') r = psimp__io_obj_face(m, p, end, lineno, off0, diag);
        else if (m && tn == 1 && t[0] == 'g') {
            const char *q = p, *e2 = end;
            while (q < e2 && psimp__io_is_space((unsigned char)*q)) ++q;
            while (e2 > q && psimp__io_is_space((unsigned char)e2[-1])) --e2;
            r = q < e2 ? psimp__io_msh_group(m, q, (size_t)(e2 - q)) : psimp__io_msh_group(m, "default", 7);
        }
        if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE)
            psimp__io_fail(diag, r, lineno, psimp__io_offset(s), "OBJ line %z: out of memory", lineno);
    }
    if (r == PSIMP_OK && s->err)
        r = psimp__io_fail(diag, s->err, lineno, psimp__io_offset(s), s->err == PSIMP_ERR_IO ? "OBJ: read failed" : "OBJ: out of memory");
    return r;
}

/* ---- XYZ ---- */
static int psimp__io_xyz_sep(int c) { return psimp__io_is_space(c) || c == ',' || c == ';'; }

static psimp_result psimp__io_xyz_read(psimp__io_src *s, psimp__io_pts *b, psimp_diag *diag)
{
    const char *line, *p, *end;
    size_t n, lineno = 0, cols = 0;
    psimp_result r = PSIMP_OK;
    size_t off0;
    psimp__io_skip_bom(s);
    while (r == PSIMP_OK) {
        double v[PSIMP__IO_NSLOT];
        size_t k = 0;
        off0 = psimp__io_offset(s); /* diag->byte_offset: start of the line */
        if (!psimp__io_next_line(s, &line, &n)) break;
        ++lineno;
        p = line;
        end = line + n;
        for (;;) {
            const char *t;
            double d = 0.0;
            int ok;
            while (p < end && psimp__io_xyz_sep((unsigned char)*p)) ++p;
            if (p >= end || *p == '#') break;
            t = p;
            while (p < end && !psimp__io_xyz_sep((unsigned char)*p) && *p != '#') ++p;
            ok = psimp__io_parse_double(t, (size_t)(p - t), &d);
            if (ok == 0)
                return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0 + (size_t)(t - line), "XYZ line %z: %t is not a number",
                                      lineno, t, (size_t)(p - t));
            if (k < 6) v[k] = ok < 0 ? (double)NAN : d;
            ++k;
        }
        if (k == 0) continue;
        if (cols == 0) {
            if (k < 3) return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0, "XYZ line %z: fewer than 3 numbers", lineno);
            cols = k;
            b->want_normals = k == 6;
            r = psimp__io_pts_room(b, 1024, 0);
            if (r) break;
        } else if (k != cols) {
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0,
                                  "XYZ line %z: %z numbers where the first line had %z", lineno, k, cols);
        }
        r = psimp__io_pts_push(b, v, lineno, diag);
    }
    if (r == PSIMP_OK && s->err) r = s->err;
    if (r == PSIMP_ERR_IO) psimp__io_fail(diag, r, lineno, psimp__io_offset(s), "XYZ: read failed after line %z", lineno);
    if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE)
        psimp__io_fail(diag, r, lineno, psimp__io_offset(s), "XYZ line %z: out of memory", lineno);
    return r;
}

/* ---- LAS ---- */
static uint32_t psimp__io_le32(const unsigned char *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static uint64_t psimp__io_le64(const unsigned char *p)
{
    return (uint64_t)psimp__io_le32(p) | ((uint64_t)psimp__io_le32(p + 4) << 32);
}
/* A little-endian int32 as a double (two's complement without implementation-defined casts). */
static double psimp__io_le32s(const unsigned char *p)
{
    uint32_t u = psimp__io_le32(p);
    return u >= 0x80000000u ? (double)u - 4294967296.0 : (double)u;
}
static double psimp__io_ledouble(const unsigned char *p)
{
    uint64_t u = psimp__io_le64(p);
    double d;
    memcpy(&d, &u, 8);
    return d;
}

/* Skips `bytes` bytes; 0 when the input ends first. */
static int psimp__io_skip(psimp__io_src *s, size_t bytes)
{
    while (bytes) {
        size_t a;
        if (!psimp__io_fill(s, 1)) return 0;
        a = s->len - s->pos;
        if (a > bytes) a = bytes;
        s->pos += a;
        bytes -= a;
    }
    return 1;
}

/* Minimum record length of LAS point formats 0..10. */
static const unsigned char psimp__io_las_reclen[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};

typedef struct psimp__io_las_info {
    unsigned fmt, reclen;
    uint64_t count;
    size_t offset;
    double sc[3], of[3];
} psimp__io_las_info;

/* Reads and checks the public header block (LAS 1.0 to 1.4). */
static psimp_result psimp__io_las_header(psimp__io_src *s, psimp__io_las_info *li, psimp_diag *diag)
{
    const unsigned char *h;
    unsigned minor, hsize;
    int k;
    if (!psimp__io_fill(s, 227))
        return psimp__io_fail(diag, s->err ? s->err : PSIMP_ERR_PARSE, 0, s->len - s->pos, "LAS: file shorter than the 227-byte header");
    h = s->p + s->pos;
    if (memcmp(h, "LASF", 4) != 0) return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 0, "LAS byte 0: no LASF signature");
    minor = h[25];
    hsize = (unsigned)h[94] | ((unsigned)h[95] << 8);
    li->offset = (size_t)psimp__io_le32(h + 96);
    li->fmt = h[104];
    li->reclen = (unsigned)h[105] | ((unsigned)h[106] << 8);
    li->count = psimp__io_le32(h + 107);
    if (h[24] != 1 || minor > 4)
        return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 24, "LAS byte 24: version %d.%d is not 1.0 to 1.4", (int)h[24], (int)minor);
    if (li->fmt & 0xC0u) /* LASzip marks compressed point formats with bit 7 (bit 6 in old versions) */
        return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 104, "LAZ is compressed and not supported; decompress with laszip first");
    if (li->fmt > 10) return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 104, "LAS byte 104: unknown point format %d", (int)li->fmt);
    if (li->reclen < psimp__io_las_reclen[li->fmt])
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 105, "LAS byte 105: record length %d is too short for point format %d",
                              (int)li->reclen, (int)li->fmt);
    if (hsize < 227 || li->offset < hsize)
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 94, "LAS byte 94: bad header size or point data offset");
    for (k = 0; k < 3; ++k) {
        li->sc[k] = psimp__io_ledouble(h + 131 + 8 * k);
        li->of[k] = psimp__io_ledouble(h + 155 + 8 * k);
        if (!psimp__isfinite(li->sc[k]) || li->sc[k] == 0.0 || !psimp__isfinite(li->of[k]))
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 131, "LAS byte 131: scale factors must be finite and non-zero, offsets finite");
    }
    if (minor >= 4 && hsize >= 375) { /* 1.4: the 64-bit count wins when set (legacy may be 0) */
        uint64_t c64;
        if (!psimp__io_fill(s, 375)) return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 247, "LAS: file shorter than the 1.4 header");
        c64 = psimp__io_le64(s->p + s->pos + 247);
        if (c64 != 0) li->count = c64;
    }
    return PSIMP_OK;
}

static psimp_result psimp__io_las_read(psimp__io_src *s, const psimp_read_options *opt, psimp__io_pts *b, psimp_diag *diag)
{
    psimp__io_las_info li;
    size_t done = 0, rem, count;
    psimp_result r;
    memset(&li, 0, sizeof(li));
    r = psimp__io_las_header(s, &li, diag);
    if (r || li.reclen == 0) return r ? r : PSIMP_ERR_INTERNAL;
    if (!psimp__io_skip(s, li.offset - psimp__io_offset(s)))
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, li.offset, "LAS byte 96: point data offset %z is past the end of the file", li.offset);
    rem = psimp__io_remaining(s);
    if (rem != SIZE_MAX && li.count > (uint64_t)(rem / li.reclen))
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, li.offset, "LAS: header says %z points but the %z bytes left hold at most %z",
                              (size_t)(li.count > (uint64_t)SIZE_MAX ? SIZE_MAX : li.count), rem, rem / li.reclen);
    if (li.count > (uint64_t)SIZE_MAX) return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, 0, 107, "LAS: point count too large");
    count = (size_t)li.count;
    b->want_class = 1;
    r = psimp__io_pts_room(b, rem == SIZE_MAX && count > 65536 ? 65536 : count, 1);
    if (r) return r;
    while (done < count) {
        size_t rows, i;
        const unsigned char *p;
        if (!psimp__io_fill(s, li.reclen))
            return psimp__io_fail(diag, s->err ? s->err : PSIMP_ERR_PARSE, 0, psimp__io_offset(s),
                                  "LAS byte %z: file ends at point %z of %z (truncated)", psimp__io_offset(s), done, count);
        rows = (s->len - s->pos) / li.reclen;
        if (rows > count - done) rows = count - done;
        r = psimp__io_pts_room(b, b->count + rows, 0);
        if (r) return r;
        p = s->p + s->pos;
        for (i = 0; i < rows; ++i, p += li.reclen) {
            unsigned cls = li.fmt >= 6 ? p[16] : (p[15] & 0x1Fu);
            double x, y, z, *q;
            if ((opt->las_drop_classes[cls >> 5] >> (cls & 31u)) & 1u) continue;
            x = psimp__io_le32s(p) * li.sc[0] + li.of[0];
            y = psimp__io_le32s(p + 4) * li.sc[1] + li.of[1];
            z = psimp__io_le32s(p + 8) * li.sc[2] + li.of[2];
            if (!psimp__isfinite(x) || !psimp__isfinite(y) || !psimp__isfinite(z)) { b->skipped++; continue; }
            q = b->xyz + 3 * b->count;
            q[0] = x; q[1] = y; q[2] = z;
            b->cls[b->count++] = (uint8_t)cls;
        }
        s->pos += rows * li.reclen;
        done += rows;
    }
    return PSIMP_OK;
}

/* ---- entry points ---- */
PSIMP_API psimp_read_options psimp_read_options_default(void)
{
    psimp_read_options o;
    memset(&o, 0, sizeof(o));
    return o;
}

PSIMP_API void psimp_read_options_drop_las_class(psimp_read_options *opt, unsigned cls)
{
    if (opt && cls < 256) opt->las_drop_classes[cls >> 5] |= (uint32_t)1u << (cls & 31u);
}

/* Guesses the format from the first bytes: "ply", "LASF", a first statement that starts with a
 * letter (OBJ), else XYZ. */
static psimp_file_format psimp__io_sniff(psimp__io_src *s)
{
    const unsigned char *p;
    size_t n, i = 0;
    psimp__io_fill(s, 4);
    p = s->p + s->pos;
    n = s->len - s->pos;
    if (n >= 3 && memcmp(p, "ply", 3) == 0) return PSIMP_FORMAT_PLY;
    if (n >= 4 && memcmp(p, "LASF", 4) == 0) return PSIMP_FORMAT_LAS;
    if (n > 65536) n = 65536;
    while (i < n) { /* first statement that is not blank or a comment */
        while (i < n && (psimp__io_is_space(p[i]) || p[i] == '\n')) ++i;
        if (i < n && p[i] == '#') { while (i < n && p[i] != '\n') ++i; continue; }
        break;
    }
    /* OBJ statements start with a keyword (v, vn, f, g, mtllib, ...); XYZ lines with a number
     * (or nan / inf, which XYZ skips) */
    if (i < n && ((p[i] >= 'a' && p[i] <= 'z') || (p[i] >= 'A' && p[i] <= 'Z')) &&
        p[i] != 'n' && p[i] != 'N' && p[i] != 'i' && p[i] != 'I')
        return PSIMP_FORMAT_OBJ;
    return PSIMP_FORMAT_XYZ;
}

static psimp_result psimp__io_cloud_run(psimp__io_src *s, psimp_file_format fmt, const psimp_read_options *opt,
                                        psimp_pointcloud *out, psimp_diag *diag)
{
    psimp__io_pts b;
    psimp_result r;
    size_t skipped;
    memset(&b, 0, sizeof(b));
    b.ctx = opt->alloc_ctx;
    if (fmt == PSIMP_FORMAT_AUTO) fmt = psimp__io_sniff(s);
    switch (fmt) {
    case PSIMP_FORMAT_PLY: r = psimp__io_ply_read(s, opt->label_property, &b, NULL, diag); break;
    case PSIMP_FORMAT_OBJ: r = psimp__io_obj_read(s, &b, NULL, diag); break;
    case PSIMP_FORMAT_XYZ: r = psimp__io_xyz_read(s, &b, diag); break;
    case PSIMP_FORMAT_LAS: r = psimp__io_las_read(s, opt, &b, diag); break;
    default: r = psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "unknown file format"); break;
    }
    skipped = b.skipped;
    if (r == PSIMP_OK) r = psimp__io_pts_finish(&b, out);
    if (r == PSIMP_OK) {
        if (diag) diag->skipped = skipped;
        if (skipped)
            psimp__io_fail(diag, PSIMP_OK, 0, 0, "skipped %z points with a NaN or infinite coordinate", skipped);
        return PSIMP_OK;
    }
    if ((r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE) && diag && !diag->message[0])
        psimp__io_fail(diag, r, 0, psimp__io_offset(s), "out of memory reading a point cloud (byte %z)", psimp__io_offset(s));
    psimp__io_pts_free(&b);
    memset(out, 0, sizeof(*out));
    return r;
}

static psimp_result psimp__io_mesh_run(psimp__io_src *s, psimp_file_format fmt, void *ctx, psimp_mesh *out,
                                       psimp_diag *diag)
{
    psimp__io_msh m;
    psimp_result r;
    size_t skipped;
    memset(&m, 0, sizeof(m));
    m.ctx = ctx;
    m.cur_group = PSIMP_NONE;
    if (fmt == PSIMP_FORMAT_AUTO) fmt = psimp__io_sniff(s) == PSIMP_FORMAT_PLY ? PSIMP_FORMAT_PLY : PSIMP_FORMAT_OBJ;
    if (fmt == PSIMP_FORMAT_PLY) r = psimp__io_ply_read(s, NULL, NULL, &m, diag);
    else if (fmt == PSIMP_FORMAT_OBJ) r = psimp__io_obj_read(s, NULL, &m, diag);
    else r = psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 0, "meshes are read from PLY or OBJ only");
    skipped = m.skipped;
    if (r == PSIMP_OK) r = psimp__io_msh_finish(&m, out);
    if (r == PSIMP_OK) {
        if (diag) diag->skipped = skipped;
        if (skipped) psimp__io_fail(diag, PSIMP_OK, 0, 0, "skipped %z faces with fewer than 3 vertices", skipped);
        return PSIMP_OK;
    }
    if ((r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE) && diag && !diag->message[0])
        psimp__io_fail(diag, r, 0, psimp__io_offset(s), "out of memory reading a mesh (byte %z)", psimp__io_offset(s));
    psimp__io_msh_free(&m);
    memset(out, 0, sizeof(*out));
    return r;
}

PSIMP_API psimp_result psimp_pointcloud_read_memory(const void *data, size_t size, psimp_file_format format,
                                                    const psimp_read_options *opt, psimp_pointcloud *out,
                                                    psimp_diag *diag)
{
    psimp__io_src s;
    psimp_read_options def = psimp_read_options_default();
    psimp__io_diag_reset(diag);
    if (out) memset(out, 0, sizeof(*out));
    if (!out || (!data && size)) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    if (!opt) opt = &def;
    psimp__io_src_memory(&s, data, size, opt->alloc_ctx);
    return psimp__io_cloud_run(&s, format, opt, out, diag);
}

PSIMP_API psimp_result psimp_mesh_read_memory(const void *data, size_t size, psimp_file_format format,
                                              void *alloc_ctx, psimp_mesh *out, psimp_diag *diag)
{
    psimp__io_src s;
    psimp__io_diag_reset(diag);
    if (out) memset(out, 0, sizeof(*out));
    if (!out || (!data && size)) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    psimp__io_src_memory(&s, data, size, alloc_ctx);
    return psimp__io_mesh_run(&s, format, alloc_ctx, out, diag);
}

#ifndef POLYSIMP_NO_STDIO
/* 1 when path ends with ".ext" (case-insensitive). */
static int psimp__io_has_ext(const char *path, const char *ext)
{
    size_t n = strlen(path), e = strlen(ext), i;
    if (n < e + 1 || path[n - e - 1] != '.') return 0;
    for (i = 0; i < e; ++i) {
        char c = path[n - e + i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (c != ext[i]) return 0;
    }
    return 1;
}

PSIMP_API psimp_result psimp_pointcloud_load(const char *path, const psimp_read_options *opt,
                                             psimp_pointcloud *out, psimp_diag *diag)
{
    psimp__io_src s;
    psimp_read_options def = psimp_read_options_default();
    psimp_file_format fmt = PSIMP_FORMAT_AUTO;
    psimp_result r;
    psimp__io_diag_reset(diag);
    if (out) memset(out, 0, sizeof(*out));
    if (!out || !path) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    if (!opt) opt = &def;
    if (psimp__io_has_ext(path, "laz"))
        return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 0, "LAZ is compressed and not supported; decompress with laszip first");
    if (psimp__io_has_ext(path, "ply")) fmt = PSIMP_FORMAT_PLY;
    else if (psimp__io_has_ext(path, "obj")) fmt = PSIMP_FORMAT_OBJ;
    else if (psimp__io_has_ext(path, "xyz") || psimp__io_has_ext(path, "txt")) fmt = PSIMP_FORMAT_XYZ;
    else if (psimp__io_has_ext(path, "las")) fmt = PSIMP_FORMAT_LAS;
    r = psimp__io_src_open(&s, path, opt->alloc_ctx, diag);
    if (r == PSIMP_OK) r = psimp__io_cloud_run(&s, fmt, opt, out, diag);
    psimp__io_src_close(&s);
    return r;
}

PSIMP_API psimp_result psimp_mesh_load(const char *path, void *alloc_ctx, psimp_mesh *out, psimp_diag *diag)
{
    psimp__io_src s;
    psimp_file_format fmt = PSIMP_FORMAT_AUTO;
    psimp_result r;
    psimp__io_diag_reset(diag);
    if (out) memset(out, 0, sizeof(*out));
    if (!out || !path) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    if (psimp__io_has_ext(path, "ply")) fmt = PSIMP_FORMAT_PLY;
    else if (psimp__io_has_ext(path, "obj")) fmt = PSIMP_FORMAT_OBJ;
    r = psimp__io_src_open(&s, path, alloc_ctx, diag);
    if (r == PSIMP_OK) r = psimp__io_mesh_run(&s, fmt, alloc_ctx, out, diag);
    psimp__io_src_close(&s);
    return r;
}

/* Buffered binary/text output. */
typedef struct psimp__io_out {
    FILE *f;
    int err;
    size_t n;
    unsigned char buf[8192];
} psimp__io_out;

static void psimp__io_put(psimp__io_out *o, const void *data, size_t n)
{
    const unsigned char *p = PSIMP__CAST(const unsigned char *, data);
    while (n) {
        size_t a = sizeof(o->buf) - o->n;
        if (a > n) a = n;
        memcpy(o->buf + o->n, p, a);
        o->n += a;
        p += a;
        n -= a;
        if (o->n == sizeof(o->buf)) {
            if (fwrite(o->buf, 1, o->n, o->f) != o->n) o->err = 1;
            o->n = 0;
        }
    }
}
static void psimp__io_puts(psimp__io_out *o, const char *s) { psimp__io_put(o, s, strlen(s)); }
/* Writes n bytes of a host-order value in little-endian order. */
static void psimp__io_put_le(psimp__io_out *o, const void *v, size_t n)
{
    unsigned char b[8];
    size_t i;
    memcpy(b, v, n);
    if (!psimp__io_host_le())
        for (i = 0; i < n / 2; ++i) { unsigned char t = b[i]; b[i] = b[n - 1 - i]; b[n - 1 - i] = t; }
    psimp__io_put(o, b, n);
}
/* The writers below put `pre` (a separator) before each ASCII value. */
static void psimp__io_put_double(psimp__io_out *o, double v, int ascii, const char *pre)
{
    if (ascii) {
        char t[32];
        psimp__io_fmt_double(t, v);
        psimp__io_puts(o, pre);
        psimp__io_puts(o, t);
    } else {
        psimp__io_put_le(o, &v, 8);
    }
}
static void psimp__io_put_uint(psimp__io_out *o, unsigned long long v, const char *pre)
{
    char t[24];
    int i = (int)sizeof(t);
    do { t[--i] = (char)('0' + (int)(v % 10u)); v /= 10u; } while (v);
    psimp__io_puts(o, pre);
    psimp__io_put(o, t + i, sizeof(t) - (size_t)i);
}
static void psimp__io_put_int(psimp__io_out *o, long long v, const char *pre)
{
    if (v < 0) { psimp__io_puts(o, pre); psimp__io_put_uint(o, (unsigned long long)(-(v + 1)) + 1u, "-"); }
    else psimp__io_put_uint(o, (unsigned long long)v, pre);
}

static psimp_result psimp__io_out_open(psimp__io_out *o, const char *path, psimp_diag *diag)
{
    o->err = 0;
    o->n = 0;
    o->f = fopen(path, "wb");
    if (!o->f) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "cannot open '%s' for writing", path);
    return PSIMP_OK;
}
static psimp_result psimp__io_out_close(psimp__io_out *o, const char *path, psimp_diag *diag)
{
    if (o->n && fwrite(o->buf, 1, o->n, o->f) != o->n) o->err = 1;
    if (fclose(o->f) != 0) o->err = 1;
    o->f = NULL;
    if (o->err) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "write to '%s' failed", path);
    return PSIMP_OK;
}

static void psimp__io_ply_head(psimp__io_out *o, int ascii, size_t nv)
{
    psimp__io_puts(o, ascii ? "ply\nformat ascii 1.0\n" : "ply\nformat binary_little_endian 1.0\n");
    psimp__io_puts(o, "comment written by polysimp.h\nelement vertex ");
    psimp__io_put_uint(o, nv, "");
    psimp__io_puts(o, "\n");
    psimp__io_puts(o, "property double x\nproperty double y\nproperty double z\n");
}

PSIMP_API psimp_result psimp_pointcloud_save_ply(const char *path, const psimp_pointcloud *cloud,
                                                 const uint8_t *rgb, int ascii, psimp_diag *diag)
{
    psimp__io_out *o;
    psimp_result r;
    size_t i, k;
    psimp__io_diag_reset(diag);
    if (!path || !cloud || (cloud->count && !cloud->xyz))
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    o = PSIMP__CAST(psimp__io_out *, psimp__alloc(cloud->alloc_ctx, sizeof(*o)));
    if (!o) return psimp__io_fail(diag, PSIMP_ERR_OUT_OF_MEMORY, 0, 0, "out of memory");
    r = psimp__io_out_open(o, path, diag);
    if (r) { psimp__free(cloud->alloc_ctx, o, sizeof(*o)); return r; }
    psimp__io_ply_head(o, ascii, cloud->count);
    if (cloud->normals) psimp__io_puts(o, "property double nx\nproperty double ny\nproperty double nz\n");
    if (rgb) psimp__io_puts(o, "property uchar red\nproperty uchar green\nproperty uchar blue\n");
    if (cloud->labels) psimp__io_puts(o, "property int label\n");
    if (cloud->classification) psimp__io_puts(o, "property uchar classification\n");
    psimp__io_puts(o, "end_header\n");
    for (i = 0; i < cloud->count && !o->err; ++i) {
        for (k = 0; k < 3; ++k) psimp__io_put_double(o, cloud->xyz[3 * i + k], ascii, k ? " " : "");
        if (cloud->normals) for (k = 0; k < 3; ++k) psimp__io_put_double(o, cloud->normals[3 * i + k], ascii, " ");
        if (rgb) {
            if (ascii) for (k = 0; k < 3; ++k) psimp__io_put_uint(o, rgb[3 * i + k], " ");
            else psimp__io_put(o, rgb + 3 * i, 3);
        }
        if (cloud->labels) {
            if (ascii) psimp__io_put_int(o, cloud->labels[i], " ");
            else psimp__io_put_le(o, &cloud->labels[i], 4);
        }
        if (cloud->classification) {
            if (ascii) psimp__io_put_uint(o, cloud->classification[i], " ");
            else psimp__io_put(o, &cloud->classification[i], 1);
        }
        if (ascii) psimp__io_puts(o, "\n");
    }
    r = psimp__io_out_close(o, path, diag);
    psimp__free(cloud->alloc_ctx, o, sizeof(*o));
    return r;
}

/* Checks offsets and indices before writing; returns the largest face size. */
static psimp_result psimp__io_mesh_check(const psimp_mesh *m, size_t *max_deg, psimp_diag *diag)
{
    size_t f, k;
    *max_deg = 0;
    if (m->vertex_count && !m->positions) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "mesh without positions");
    if (m->face_count && (!m->face_offsets || !m->face_indices))
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "mesh without face arrays");
    for (f = 0; f < m->face_count; ++f) {
        psimp_index a = m->face_offsets[f], b = m->face_offsets[f + 1];
        if (b < a) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, f, "face %z: offsets decrease", f);
        if (b - a > *max_deg) *max_deg = b - a;
        for (k = a; k < b; ++k)
            if (m->face_indices[k] >= m->vertex_count)
                return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, f, "face %z: vertex index out of range", f);
        if (m->face_group && m->face_group[f] >= m->group_count)
            return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, f, "face %z: group out of range", f);
    }
    return PSIMP_OK;
}

static void psimp__io_mesh_obj(psimp__io_out *o, const psimp_mesh *m)
{
    size_t v, f, k;
    psimp_index g = PSIMP_NONE;
    psimp__io_puts(o, "# written by polysimp.h\n");
    for (v = 0; v < m->vertex_count && !o->err; ++v) {
        psimp__io_puts(o, "v");
        for (k = 0; k < 3; ++k) psimp__io_put_double(o, m->positions[3 * v + k], 1, " ");
        psimp__io_puts(o, "\n");
    }
    for (f = 0; f < m->face_count && !o->err; ++f) {
        if (m->face_group && m->face_group[f] != g) {
            g = m->face_group[f];
            psimp__io_puts(o, "g ");
            if (m->groups[g].name[0]) {
                char name[65];
                size_t i, n = strlen(m->groups[g].name);
                if (n > 64) n = 64;
                memcpy(name, m->groups[g].name, n);
                name[n] = '\0';
                for (i = 0; i < n; ++i) if (name[i] == '\n' || name[i] == '\r') name[i] = '_';
                psimp__io_puts(o, name);
            } else {
                psimp__io_put_uint(o, g, "group_");
            }
            psimp__io_puts(o, "\n");
        }
        psimp__io_puts(o, "f");
        for (k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k)
            psimp__io_put_uint(o, (unsigned long long)m->face_indices[k] + 1u, " ");
        psimp__io_puts(o, "\n");
    }
}

static void psimp__io_mesh_ply(psimp__io_out *o, const psimp_mesh *m, int ascii, size_t max_deg)
{
    size_t v, f, k;
    int wide = max_deg > 255;
    psimp__io_ply_head(o, ascii, m->vertex_count);
    psimp__io_puts(o, "element face ");
    psimp__io_put_uint(o, m->face_count, "");
    psimp__io_puts(o, wide ? "\nproperty list uint int vertex_indices\nend_header\n"
                           : "\nproperty list uchar int vertex_indices\nend_header\n");
    for (v = 0; v < m->vertex_count && !o->err; ++v) {
        for (k = 0; k < 3; ++k) psimp__io_put_double(o, m->positions[3 * v + k], ascii, k ? " " : "");
        if (ascii) psimp__io_puts(o, "\n");
    }
    for (f = 0; f < m->face_count && !o->err; ++f) {
        uint32_t n = m->face_offsets[f + 1] - m->face_offsets[f];
        if (ascii) psimp__io_put_uint(o, n, "");
        else if (wide) psimp__io_put_le(o, &n, 4);
        else { unsigned char c = (unsigned char)n; psimp__io_put(o, &c, 1); }
        for (k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k) {
            int32_t ix = (int32_t)m->face_indices[k];
            if (ascii) psimp__io_put_uint(o, m->face_indices[k], " ");
            else psimp__io_put_le(o, &ix, 4);
        }
        if (ascii) psimp__io_puts(o, "\n");
    }
}

PSIMP_API psimp_result psimp_mesh_save(const char *path, const psimp_mesh *mesh, int ascii_ply, psimp_diag *diag)
{
    psimp__io_out *o;
    psimp_result r;
    size_t max_deg;
    int obj;
    psimp__io_diag_reset(diag);
    if (!path || !mesh) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    obj = psimp__io_has_ext(path, "obj");
    if (!obj && !psimp__io_has_ext(path, "ply"))
        return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 0, "mesh files are written as .obj or .ply");
    r = psimp__io_mesh_check(mesh, &max_deg, diag);
    if (r) return r;
    if (mesh->vertex_count > (size_t)0x7FFFFFFF)
        return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, 0, 0, "too many vertices for int indices");
    o = PSIMP__CAST(psimp__io_out *, psimp__alloc(mesh->alloc_ctx, sizeof(*o)));
    if (!o) return psimp__io_fail(diag, PSIMP_ERR_OUT_OF_MEMORY, 0, 0, "out of memory");
    r = psimp__io_out_open(o, path, diag);
    if (r == PSIMP_OK) {
        if (obj) psimp__io_mesh_obj(o, mesh);
        else psimp__io_mesh_ply(o, mesh, ascii_ply, max_deg);
        r = psimp__io_out_close(o, path, diag);
    }
    psimp__free(mesh->alloc_ctx, o, sizeof(*o));
    return r;
}
#endif /* POLYSIMP_NO_STDIO */
