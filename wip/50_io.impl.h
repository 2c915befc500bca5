/* =========================================================================
 * >>io   PLY, OBJ, XYZ, LAS readers and writers; segment text files    [impl]
 * =========================================================================
 * Every reader pulls bytes from a psimp__io_src: a window over a memory buffer, or over a FILE
 * refilled in 1 MiB chunks (grown only to hold one line or token, so lines of any length work).
 * Header counts are checked against the bytes that remain before anything is reserved; when the
 * size is unknown (a pipe) arrays grow by doubling, so memory stays proportional to the input.
 * Numbers: a Clinger fast path (<= 19 digits, |exp| <= 22, exact) else strtod on a copy with the
 * locale's decimal point, so setlocale() in the host program does not break parsing.
 * Binary PLY vertices with fixed-size rows take specialised loops (float/double xyz first). */
#include <stdarg.h>
#include <locale.h>

#define PSIMP__IO_CHUNK ((size_t)1 << 20)

/* ---- diagnostics: a tiny formatter (no stdio needed): %s, %z size_t, %d int, %t token ---- */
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
            for (k = 0; k < lim && n < sizeof(buf) - 1; ++k) {
                unsigned char c = (unsigned char)t[k];
                buf[n++] = (c >= 32 && c < 127) ? (char)c : '?';
            }
            if (tn > lim) { s = "..."; slen = 3; } else continue;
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

PSIMP__MAYBE_UNUSED static void psimp__io_src_memory(psimp__io_src *s, const void *data, size_t size, void *ctx)
{
    memset(s, 0, sizeof(*s));
    s->p = PSIMP__CAST(const unsigned char *, data);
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
    const char *line, *p, *end, *tok;
    size_t n, tn;
    psimp__io_skip_bom(s);
    while (psimp__io_next_line(s, &line, &n)) {
        double v[4];
        int k = 0;
        ++lineno;
        p = line;
        end = line + n;
        while (psimp__io_line_token(&p, end, 1, &tok, &tn)) {
            double d = 0.0;
            int ok = psimp__io_parse_double(tok, tn, &d);
            if (ok == 0) {
                r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, psimp__io_offset(s),
                                   "segments line %z: %t is not a number", lineno, tok, tn);
                goto fail;
            }
            if (ok < 0) {
                r = psimp__io_fail(diag, PSIMP_ERR_NONFINITE, lineno, psimp__io_offset(s),
                                   "segments line %z: %t is NaN, infinite or too large", lineno, tok, tn);
                goto fail;
            }
            if (k == 4) {
                r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, psimp__io_offset(s),
                                   "segments line %z: more than 4 numbers (expected x0 y0 x1 y1)", lineno);
                goto fail;
            }
            v[k++] = d;
        }
        if (k == 0) continue;
        if (k != 4) {
            r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, psimp__io_offset(s),
                               "segments line %z: %d numbers, expected 4 (x0 y0 x1 y1)", lineno, k);
            goto fail;
        }
        r = PSIMP__GROW(s->ctx, segs, cap, count + 1);
        if (r != PSIMP_OK) goto fail;
        segs[count].x0 = v[0]; segs[count].y0 = v[1]; segs[count].x1 = v[2]; segs[count].y1 = v[3];
        ++count;
    }
    if (s->err) { r = psimp__io_fail(diag, s->err, lineno, psimp__io_offset(s), "segments: read failed"); goto fail; }
    r = psimp__io_shrink(s->ctx, (void **)(void *)&segs, cap * sizeof(*segs), count * sizeof(*segs));
    if (r != PSIMP_OK) goto fail;
    *out = segs;
    *out_count = count;
    return PSIMP_OK;
fail:
    if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE)
        psimp__io_fail(diag, r, lineno, psimp__io_offset(s), "segments line %z: out of memory", lineno);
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
    s->p = NULL;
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
