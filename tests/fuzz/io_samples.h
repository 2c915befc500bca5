/* tests/fuzz/io_samples.h - small in-memory sample files for the io tests and the fuzz seeds:
 * a byte builder, PLY rows of any scalar type in any encoding, and LAS files written by hand.
 * Test code: plain malloc is fine here (it is not the library). */
#ifndef PSIMP_IO_SAMPLES_H
#define PSIMP_IO_SAMPLES_H
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stdint.h>

#if defined(__GNUC__) || defined(__clang__)
#define SAMPLE_UNUSED __attribute__((unused))
#else
#define SAMPLE_UNUSED
#endif

typedef struct sb { unsigned char *p; size_t n, cap; } sb;
SAMPLE_UNUSED static void sb_put(sb *b, const void *d, size_t n)
{
    if (b->n + n + 1 > b->cap) {
        size_t c = b->cap ? b->cap : 256;
        while (c < b->n + n + 1) c *= 2;
        b->p = (unsigned char *)realloc(b->p, c);
        if (!b->p) abort();
        b->cap = c;
    }
    if (n) memcpy(b->p + b->n, d, n);
    b->n += n;
    b->p[b->n] = 0;
}
SAMPLE_UNUSED static void sb_printf(sb *b, const char *fmt, ...)
{
    char tmp[4096];
    va_list ap;
    int k;
    va_start(ap, fmt);
    k = vsnprintf(tmp, sizeof(tmp), fmt, ap);
    va_end(ap);
    if (k > 0) sb_put(b, tmp, (size_t)k < sizeof(tmp) ? (size_t)k : sizeof(tmp) - 1);
}
SAMPLE_UNUSED static void sb_free(sb *b) { free(b->p); b->p = NULL; b->n = b->cap = 0; }
SAMPLE_UNUSED static int sb_host_le(void) { const uint16_t one = 1; unsigned char c; memcpy(&c, &one, 1); return c == 1; }
/* Appends the n bytes of v in little (big = 0) or big (big = 1) endian order. */
SAMPLE_UNUSED static void sb_bytes(sb *b, const void *v, size_t n, int big)
{
    unsigned char t[8];
    size_t i;
    memcpy(t, v, n);
    if (big == sb_host_le())
        for (i = 0; i < n / 2; ++i) { unsigned char c = t[i]; t[i] = t[n - 1 - i]; t[n - 1 - i] = c; }
    sb_put(b, t, n);
}
/* PLY scalar types, in the reader's order: char uchar short ushort int uint float double. */
static const char *const sample_type_name[8] = {"char", "uchar", "short", "ushort", "int", "uint", "float", "double"};
static const char *const sample_type_alias[8] = {"int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
/* Appends value v as PLY type t; enc 0 ascii (with separator), 1 little, 2 big endian. */
SAMPLE_UNUSED static void sb_ply_value(sb *b, int t, double v, int enc)
{
    if (enc == 0) {
        if (t >= 6) sb_printf(b, "%.17g ", v);
        else sb_printf(b, "%.0f ", v);
        return;
    }
    switch (t) {
    case 0: { int8_t x = (int8_t)v; sb_bytes(b, &x, 1, enc == 2); break; }
    case 1: { uint8_t x = (uint8_t)v; sb_bytes(b, &x, 1, enc == 2); break; }
    case 2: { int16_t x = (int16_t)v; sb_bytes(b, &x, 2, enc == 2); break; }
    case 3: { uint16_t x = (uint16_t)v; sb_bytes(b, &x, 2, enc == 2); break; }
    case 4: { int32_t x = (int32_t)v; sb_bytes(b, &x, 4, enc == 2); break; }
    case 5: { uint32_t x = (uint32_t)v; sb_bytes(b, &x, 4, enc == 2); break; }
    case 6: { float x = (float)v; sb_bytes(b, &x, 4, enc == 2); break; }
    default: sb_bytes(b, &v, 8, enc == 2); break;
    }
}
static const char *const sample_enc_name[3] = {"ascii", "binary_little_endian", "binary_big_endian"};

/* A LAS file: version 1.minor, point format fmt, n points (x y z in metres, classes), record
 * length reclen (0 = the minimum of the format), scale 0.001 and an offset. */
static const unsigned sample_las_min[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
SAMPLE_UNUSED static void sb_u16(sb *b, unsigned v) { uint16_t x = (uint16_t)v; sb_bytes(b, &x, 2, 0); }
SAMPLE_UNUSED static void sb_u32(sb *b, uint32_t v) { sb_bytes(b, &v, 4, 0); }
SAMPLE_UNUSED static void sb_u64(sb *b, uint64_t v) { sb_bytes(b, &v, 8, 0); }
SAMPLE_UNUSED static void sb_f64(sb *b, double v) { sb_bytes(b, &v, 8, 0); }
SAMPLE_UNUSED static void sb_zero(sb *b, size_t n) { static const unsigned char z[64] = {0}; while (n) { size_t k = n > 64 ? 64 : n; sb_put(b, z, k); n -= k; } }
SAMPLE_UNUSED static void sample_las(sb *b, int minor, int fmt, size_t n, const double *xyz, const unsigned char *cls,
                       unsigned reclen, uint32_t legacy_count, uint64_t count64)
{
    unsigned hsize = minor >= 4 ? 375 : (minor == 3 ? 235 : 227);
    unsigned vlr = 54; /* one empty VLR header, to test the point data offset */
    size_t i, start = b->n;
    double sc = 0.001, of[3] = {500000.0, 5000000.0, 100.0};
    if (!reclen) reclen = sample_las_min[fmt];
    sb_put(b, "LASF", 4);
    sb_zero(b, 20);                       /* source id, encoding, GUID */
    { unsigned char v[2]; v[0] = 1; v[1] = (unsigned char)minor; sb_put(b, v, 2); }
    sb_zero(b, 64);                       /* system id, software */
    sb_u16(b, 1); sb_u16(b, 2026);        /* day, year */
    sb_u16(b, hsize);
    sb_u32(b, hsize + vlr);               /* offset to point data */
    sb_u32(b, 1);                         /* VLR count */
    { unsigned char f = (unsigned char)fmt; sb_put(b, &f, 1); }
    sb_u16(b, reclen);
    sb_u32(b, legacy_count);
    sb_zero(b, 20);                       /* points by return */
    sb_f64(b, sc); sb_f64(b, sc); sb_f64(b, sc);
    sb_f64(b, of[0]); sb_f64(b, of[1]); sb_f64(b, of[2]);
    sb_zero(b, 48);                       /* bounds */
    if (minor >= 3) sb_u64(b, 0);         /* waveform start */
    if (minor >= 4) { sb_u64(b, 0); sb_u32(b, 0); sb_u64(b, count64); sb_zero(b, 120); }
    if (b->n - start != hsize) abort();
    sb_zero(b, vlr);
    for (i = 0; i < n; ++i) {
        size_t r0 = b->n;
        int k;
        for (k = 0; k < 3; ++k) {
            double q = (xyz[3 * i + k] - of[k]) / sc;
            int32_t v = (int32_t)(q < 0 ? q - 0.5 : q + 0.5);
            sb_bytes(b, &v, 4, 0);
        }
        sb_u16(b, 100);                   /* intensity */
        if (fmt >= 6) {
            unsigned char t[3]; t[0] = 0x11; t[1] = 0; t[2] = cls[i];
            sb_put(b, t, 3);
        } else {
            unsigned char t[2]; t[0] = 0x09; t[1] = (unsigned char)(cls[i] | 0x20); /* keypoint flag set */
            sb_put(b, t, 2);
        }
        sb_zero(b, reclen - (b->n - r0));
    }
}
/* sample_las's file with VLRs `vlrs` (n bytes, k records) put before its empty one. */
SAMPLE_UNUSED static void sample_las_vlrs(sb *out, const unsigned char *vlrs, size_t n, unsigned k)
{
    static const double xyz[6] = {500001.5, 5000002.25, 101.0, 500003.0, 5000004.0, 99.5};
    static const unsigned char cls[2] = {2, 6};
    sb b = {0, 0, 0};
    uint32_t off, nv;
    sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0);
    memcpy(&off, b.p + 96, 4); memcpy(&nv, b.p + 100, 4);
    off += (uint32_t)n; nv += k;
    memcpy(b.p + 96, &off, 4); memcpy(b.p + 100, &nv, 4);
    sb_put(out, b.p, 227);
    sb_put(out, vlrs, n);
    sb_put(out, b.p + 227, b.n - 227);
    sb_free(&b);
}
/* A VLR header (54 bytes): user id, record id, data length. */
SAMPLE_UNUSED static void sample_vlr_head(sb *b, const char *user, unsigned rec, size_t len)
{
    char u[16];
    memset(u, 0, sizeof u);
    memcpy(u, user, strlen(user));
    sb_zero(b, 2);
    sb_put(b, u, 16);
    sb_u16(b, rec);
    sb_u16(b, (unsigned)len);
    sb_zero(b, 32);
}
/* A GeoKey directory VLR (LASF_Projection 34735) with two keys whose values are inline. */
SAMPLE_UNUSED static void sample_geokeys(sb *b, unsigned key1, unsigned val1, unsigned key2, unsigned val2)
{
    sample_vlr_head(b, "LASF_Projection", 34735, 8 + 2 * 8);
    sb_u16(b, 1); sb_u16(b, 1); sb_u16(b, 0); sb_u16(b, 2);
    sb_u16(b, key1); sb_u16(b, 0); sb_u16(b, 1); sb_u16(b, val1);
    sb_u16(b, key2); sb_u16(b, 0); sb_u16(b, 1); sb_u16(b, val2);
}
#endif
