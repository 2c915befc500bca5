/* tests/fuzz/laz_samples.h - LAZ variants for the tests and the fuzz seeds, built from a real
 * LAZ file (tests/data/autzen_trim.laz): an arithmetic encoder and integer compressor (the
 * mirror of the library's decoder, using its models) re-encode the chunk table, so that a test
 * can keep a prefix of the chunks, switch to variable chunks, move the table offset to the end
 * of the file or make the table lie. Include after polysimp.h with POLYSIMP_IMPLEMENTATION and
 * io_samples.h. Test code: plain malloc is fine here. */
#ifndef PSIMP_LAZ_SAMPLES_H
#define PSIMP_LAZ_SAMPLES_H

typedef struct lzw { sb *o; size_t start; uint32_t base, length; } lzw;
SAMPLE_UNUSED static void lzw_init(lzw *w, sb *o) { w->o = o; w->start = o->n; w->base = 0; w->length = 0xFFFFFFFFu; }
SAMPLE_UNUSED static void lzw_carry(lzw *w)
{
    size_t i = w->o->n;
    while (i > w->start) {
        --i;
        if (w->o->p[i] == 0xFF) w->o->p[i] = 0;
        else { w->o->p[i]++; return; }
    }
}
SAMPLE_UNUSED static void lzw_renorm(lzw *w)
{
    do {
        unsigned char c = (unsigned char)(w->base >> 24);
        sb_put(w->o, &c, 1);
        w->base <<= 8;
    } while ((w->length <<= 8) < PSIMP__LAZ_MINLEN);
}
SAMPLE_UNUSED static void lzw_bit(lzw *w, psimp__laz_bit *m, unsigned bit)
{
    uint32_t x = m->p0 * (w->length >> PSIMP__LAZ_BM_SHIFT);
    if (!bit) { w->length = x; ++m->c0; }
    else {
        uint32_t b0 = w->base;
        w->base += x; w->length -= x;
        if (b0 > w->base) lzw_carry(w);
    }
    if (w->length < PSIMP__LAZ_MINLEN) lzw_renorm(w);
    if (--m->until == 0) psimp__laz_bit_update(m);
}
SAMPLE_UNUSED static void lzw_sym(lzw *w, psimp__laz_model *m, uint32_t sym)
{
    uint32_t x, b0 = w->base;
    if (sym == m->n - 1) { x = m->dc[2 * sym] * (w->length >> PSIMP__LAZ_DM_SHIFT); w->base += x; w->length -= x; }
    else {
        w->length >>= PSIMP__LAZ_DM_SHIFT;
        x = m->dc[2 * sym] * w->length;
        w->base += x;
        w->length = m->dc[2 * sym + 2] * w->length - x;
    }
    if (b0 > w->base) lzw_carry(w);
    if (w->length < PSIMP__LAZ_MINLEN) lzw_renorm(w);
    ++m->dc[2 * sym + 1];
    if (--m->until == 0) psimp__laz_model_update(m);
}
SAMPLE_UNUSED static void lzw_raw(lzw *w, unsigned bits, uint32_t v)
{
    uint32_t b0;
    if (bits > 19) { lzw_raw(w, 16, v & 0xFFFFu); v >>= 16; bits -= 16; }
    b0 = w->base;
    w->base += v * (w->length >>= bits);
    if (b0 > w->base) lzw_carry(w);
    if (w->length < PSIMP__LAZ_MINLEN) lzw_renorm(w);
}
SAMPLE_UNUSED static void lzw_done(lzw *w)
{
    uint32_t b0 = w->base;
    int another = 1;
    static const unsigned char z[3] = {0, 0, 0};
    if (w->length > 2 * PSIMP__LAZ_MINLEN) { w->base += PSIMP__LAZ_MINLEN; w->length = PSIMP__LAZ_MINLEN >> 1; }
    else { w->base += PSIMP__LAZ_MINLEN >> 1; w->length = PSIMP__LAZ_MINLEN >> 9; another = 0; }
    if (b0 > w->base) lzw_carry(w);
    lzw_renorm(w);
    sb_put(w->o, z, another ? 3 : 2);
}
/* Codes `real` against `pred` in context ctx (the mirror of psimp__laz_ic_dec). */
SAMPLE_UNUSED static void lzw_ic(lzw *w, psimp__laz_ic *ic, uint32_t pred, uint32_t real, uint32_t ctx)
{
    int64_t c;
    uint32_t c1, k = 0, cu;
    if (ic->range) {
        c = (int64_t)real - (int64_t)pred;
        if (c < -(int64_t)(ic->range / 2)) c += ic->range;
        else if (c > (int64_t)(ic->range / 2) - 1) c -= ic->range;
    } else c = psimp__laz_i32(real - pred);
    c1 = c <= 0 ? (uint32_t)(-c) : (uint32_t)(c - 1);
    while (c1) { c1 >>= 1; ++k; }
    lzw_sym(w, &ic->mb[ctx], k);
    ic->k = k;
    if (!k) { lzw_bit(w, &ic->c0, (unsigned)c); return; }
    if (k == 32) return;
    cu = c < 0 ? (uint32_t)(c + (int64_t)((1ull << k) - 1)) : (uint32_t)(c - 1);
    if (k <= PSIMP__LAZ_IC_HIGH) lzw_sym(w, &ic->corr[k - 1], cu);
    else {
        uint32_t k1 = k - PSIMP__LAZ_IC_HIGH;
        lzw_sym(w, &ic->corr[k - 1], cu >> k1);
        lzw_raw(w, k1, cu & ((1u << k1) - 1));
    }
}

/* Where things are in a LAZ buffer, and its chunk table. */
typedef struct laz_layout {
    size_t data, first, table, vlr, nch, reclen; /* vlr: the laszip VLR's payload */
    uint64_t sizes[64], counts[64];
    uint32_t chunk_size;
} laz_layout;
SAMPLE_UNUSED static uint32_t laz_le32(const unsigned char *p) { return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24); }
SAMPLE_UNUSED static void laz_set32(unsigned char *p, uint32_t v) { p[0] = (unsigned char)v; p[1] = (unsigned char)(v >> 8); p[2] = (unsigned char)(v >> 16); p[3] = (unsigned char)(v >> 24); }
SAMPLE_UNUSED static void laz_set64(unsigned char *p, uint64_t v) { laz_set32(p, (uint32_t)v); laz_set32(p + 4, (uint32_t)(v >> 32)); }
/* 0 when the buffer is not a LAZ file this helper understands. */
SAMPLE_UNUSED static int laz_parse(const unsigned char *f, size_t n, laz_layout *L)
{
    size_t p, i, nv;
    psimp__laz_ac a;
    psimp__laz_ic ic;
    uint32_t ls = 0, lp = 0;
    memset(L, 0, sizeof(*L));
    if (n < 227 || memcmp(f, "LASF", 4)) return 0;
    p = (size_t)f[94] | ((size_t)f[95] << 8);
    L->data = laz_le32(f + 96);
    nv = laz_le32(f + 100);
    L->reclen = (size_t)f[105] | ((size_t)f[106] << 8);
    for (i = 0; i < nv && p + 54 <= L->data; ++i) {
        size_t len = (size_t)f[p + 20] | ((size_t)f[p + 21] << 8);
        if (!memcmp(f + p + 2, "laszip encoded", 15)) L->vlr = p + 54;
        p += 54 + len;
    }
    if (!L->vlr || L->data + 8 > n) return 0;
    L->chunk_size = laz_le32(f + L->vlr + 12);
    L->first = L->data + 8;
    L->table = laz_le32(f + L->data);
    if (L->table + 8 > n) return 0;
    L->nch = laz_le32(f + L->table + 4);
    if (L->nch > 64) return 0;
    if (psimp__laz_ic_alloc(NULL, &ic, 32, 2)) return 0;
    psimp__laz_ic_init(&ic);
    psimp__laz_ac_init(&a, f + L->table + 8, f + n);
    for (i = 0; i < L->nch; ++i) {
        if (L->chunk_size == 0xFFFFFFFFu) L->counts[i] = lp = psimp__laz_ic_dec(&a, &ic, lp, 0);
        else L->counts[i] = L->chunk_size;
        L->sizes[i] = ls = psimp__laz_ic_dec(&a, &ic, ls, 1);
    }
    psimp__laz_ic_free(NULL, &ic);
    return !a.bad;
}
/* Appends a chunk table of nch chunks (counts coded when counts != NULL). */
SAMPLE_UNUSED static void laz_put_table(sb *o, size_t nch, const uint64_t *sizes, const uint64_t *counts)
{
    psimp__laz_ic ic;
    lzw w;
    size_t i;
    uint32_t ls = 0, lp = 0;
    unsigned char h[8];
    laz_set32(h, 0); laz_set32(h + 4, (uint32_t)nch);
    sb_put(o, h, 8);
    if (!nch) return;
    if (psimp__laz_ic_alloc(NULL, &ic, 32, 2)) abort();
    psimp__laz_ic_init(&ic);
    lzw_init(&w, o);
    for (i = 0; i < nch; ++i) {
        if (counts) { lzw_ic(&w, &ic, lp, (uint32_t)counts[i], 0); lp = (uint32_t)counts[i]; }
        lzw_ic(&w, &ic, ls, (uint32_t)sizes[i], 1);
        ls = (uint32_t)sizes[i];
    }
    lzw_done(&w);
    psimp__laz_ic_free(NULL, &ic);
}
/* A new LAZ: the header and VLRs of f with point count `count` and chunk size chunk_size (the
 * VLR field; 0xFFFFFFFF: variable, counts coded), the nbytes of chunks, then a table of nch
 * chunks. at_end: the table offset is -1 and the real one ends the file (as a streaming writer
 * leaves it). */
SAMPLE_UNUSED static void laz_rebuild(sb *o, const unsigned char *f, const laz_layout *L, uint64_t count, uint32_t chunk_size,
                                      const unsigned char *chunks, size_t nbytes, size_t nch, const uint64_t *sizes,
                                      const uint64_t *counts, int at_end)
{
    size_t table, start = o->n;
    sb_put(o, f, L->first);
    sb_put(o, chunks, nbytes);
    table = L->first + nbytes;
    laz_set64(o->p + start + L->data, at_end ? ~(uint64_t)0 : (uint64_t)table);
    laz_set32(o->p + start + 107, count < 0xFFFFFFFFull ? (uint32_t)count : 0);
    if (f[25] >= 4) laz_set64(o->p + start + 247, count);
    laz_set32(o->p + start + L->vlr + 12, chunk_size);
    laz_put_table(o, nch, sizes, chunk_size == 0xFFFFFFFFu ? counts : NULL);
    if (at_end) { unsigned char t[8]; laz_set64(t, table); sb_put(o, t, 8); }
}
/* The bytes the first n points of chunk 0 take (raw first record included); 0 on failure. */
SAMPLE_UNUSED static size_t laz_prefix_bytes(const unsigned char *f, size_t size, size_t n)
{
    psimp__io_src s;
    psimp__io_las_info li;
    psimp__laz z;
    unsigned char rec[1024];
    size_t i, used = 0;
    psimp__io_src_memory(&s, f, size, NULL);
    memset(&li, 0, sizeof(li));
    memset(&z, 0, sizeof(z));
    if (psimp__io_las_header(&s, &li, NULL) || li.reclen > sizeof(rec) || psimp__io_laz_open(&s, &li, &z, NULL)) { psimp__laz_free(&z); return 0; }
    memcpy(rec, f + li.offset + 8, li.reclen);
    psimp__laz_chunk_init(&z, rec);
    psimp__laz_ac_init(&z.ac, f + li.offset + 8 + li.reclen, f + size);
    for (i = 1; i < n; ++i)
        if (psimp__laz_next(&z, rec)) break;
    if (i == n && !z.ac.bad) used = (size_t)(z.ac.p - (f + li.offset + 8));
    psimp__laz_free(&z);
    return used;
}
/* ---- a small LAZ writer (point formats 0-5, extra bytes), for round trips ----
 * It codes every field of every point (all change bits set) and picks simple but valid forms
 * (gps time: a 32-bit difference or the full value; wave packets: same, next, difference or raw
 * offset), so that every decoder path of the items is reached. It shares the decoder's state
 * structs: after each point both sides hold the same state. */
static const unsigned laz_item_sizes[11] = {20, 28, 26, 34, 57, 63};
static void laz_enc_p10(lzw *w, psimp__laz_p10 *s, const unsigned char *rec)
{
    unsigned char *l = s->last;
    unsigned r, n, m, lv, one;
    uint32_t d, kb, med;
    lzw_sym(w, &s->changed, 63);
    lzw_sym(w, psimp__laz_p10_lazy(NULL, s, 0, l[14]), rec[14]);
    l[14] = rec[14];
    r = l[14] & 7u; n = (l[14] >> 3) & 7u;
    m = psimp__laz_rmap[n][r]; lv = psimp__laz_rlevel[n][r];
    lzw_ic(w, &s->ic_int, s->lint[m], psimp__laz_le16(rec + 12), m < 3 ? m : 3);
    s->lint[m] = (uint16_t)psimp__laz_le16(rec + 12);
    lzw_sym(w, psimp__laz_p10_lazy(NULL, s, 1, l[15]), rec[15]);
    lzw_sym(w, &s->scan[(l[14] >> 6) & 1u], (unsigned char)(rec[16] - l[16]));
    lzw_sym(w, psimp__laz_p10_lazy(NULL, s, 2, l[17]), rec[17]);
    lzw_ic(w, &s->ic_psid, psimp__laz_le16(l + 18), psimp__laz_le16(rec + 18), 0);
    one = n == 1;
    d = psimp__io_le32(rec) - psimp__io_le32(l);
    med = (uint32_t)s->mx[m].v[2];
    lzw_ic(w, &s->ic_dx, med, d, one);
    psimp__laz_med5_add(&s->mx[m], psimp__laz_i32(d));
    kb = s->ic_dx.k;
    d = psimp__io_le32(rec + 4) - psimp__io_le32(l + 4);
    med = (uint32_t)s->my[m].v[2];
    lzw_ic(w, &s->ic_dy, med, d, one + (kb < 20 ? kb & ~1u : 20));
    psimp__laz_med5_add(&s->my[m], psimp__laz_i32(d));
    kb = (s->ic_dx.k + s->ic_dy.k) / 2;
    lzw_ic(w, &s->ic_z, s->lh[lv], psimp__io_le32(rec + 8), one + (kb < 18 ? kb & ~1u : 18));
    s->lh[lv] = psimp__io_le32(rec + 8);
    memcpy(l, rec, 20);
}
static void laz_enc_gps(lzw *w, psimp__laz_gps *s, const unsigned char *rec)
{
    uint64_t t = psimp__io_le64(rec);
    unsigned L = s->last;
    uint64_t du = t - s->lt[L];
    int fits = (int64_t)du >= -(int64_t)0x7FFFFFFF && (int64_t)du <= 0x7FFFFFFF;
    int32_t d = fits ? psimp__laz_i32((uint32_t)du) : 0;
    if (s->ld[L] == 0) {
        if (fits && d == 0) { lzw_sym(w, &s->zero, 0); return; }
        if (fits) { lzw_sym(w, &s->zero, 1); lzw_ic(w, &s->ic, 0, (uint32_t)d, 0); s->ld[L] = d; s->lt[L] = t; s->mec[L] = 0; return; }
        lzw_sym(w, &s->zero, 2);
    } else {
        if (fits && d == 0) { lzw_sym(w, &s->multi, PSIMP__LAZ_GPS_UNCHANGED); return; }
        if (fits) { lzw_sym(w, &s->multi, 1); lzw_ic(w, &s->ic, (uint32_t)s->ld[L], (uint32_t)d, 1); s->lt[L] = t; s->mec[L] = 0; return; }
        lzw_sym(w, &s->multi, PSIMP__LAZ_GPS_FULL);
    }
    lzw_ic(w, &s->ic, (uint32_t)(s->lt[L] >> 32), (uint32_t)(t >> 32), 8);
    lzw_raw(w, 32, (uint32_t)t);
    s->next = (s->next + 1) & 3u;
    s->lt[s->next] = t;
    s->last = s->next;
    s->ld[s->last] = 0;
    s->mec[s->last] = 0;
}
static void laz_enc_rgb(lzw *w, psimp__laz_rgb *s, const unsigned char *rec)
{
    unsigned c[3], *l = s->last, i;
    int diff, d2;
    for (i = 0; i < 3; ++i) c[i] = psimp__laz_le16(rec + 2 * i);
    lzw_sym(w, &s->used, 127);
    lzw_sym(w, &s->d[0], (c[0] - l[0]) & 255u);
    lzw_sym(w, &s->d[1], ((c[0] >> 8) - (l[0] >> 8)) & 255u);
    diff = (int)(c[0] & 255u) - (int)(l[0] & 255u);
    lzw_sym(w, &s->d[2], (unsigned)((int)(c[1] & 255u) - psimp__laz_clamp(diff + (int)(l[1] & 255u))) & 255u);
    d2 = (diff + ((int)(c[1] & 255u) - (int)(l[1] & 255u))) / 2;
    lzw_sym(w, &s->d[4], (unsigned)((int)(c[2] & 255u) - psimp__laz_clamp(d2 + (int)(l[2] & 255u))) & 255u);
    diff = (int)(c[0] >> 8) - (int)(l[0] >> 8);
    lzw_sym(w, &s->d[3], (unsigned)((int)(c[1] >> 8) - psimp__laz_clamp(diff + (int)(l[1] >> 8))) & 255u);
    d2 = (diff + ((int)(c[1] >> 8) - (int)(l[1] >> 8))) / 2;
    lzw_sym(w, &s->d[5], (unsigned)((int)(c[2] >> 8) - psimp__laz_clamp(d2 + (int)(l[2] >> 8))) & 255u);
    for (i = 0; i < 3; ++i) l[i] = c[i];
}
static void laz_enc_byte(lzw *w, psimp__laz_byte *s, const unsigned char *rec)
{
    unsigned i;
    for (i = 0; i < s->n; ++i) { lzw_sym(w, &s->m[i], (unsigned char)(rec[i] - s->last[i])); s->last[i] = rec[i]; }
}
static void laz_enc_wp(lzw *w, psimp__laz_wp *s, const unsigned char *rec)
{
    const unsigned char *t = rec + 1;
    unsigned char *l = s->last;
    uint64_t off = psimp__io_le64(t), lo = psimp__io_le64(l), du = off - lo;
    uint32_t c;
    int i;
    lzw_sym(w, &s->index, rec[0]);
    c = off == lo ? 0 : off == lo + psimp__io_le32(l + 8) ? 1
      : ((int64_t)du >= -(int64_t)0x7FFFFFFF && (int64_t)du <= 0x7FFFFFFF) ? 2 : 3;
    lzw_sym(w, &s->off[s->sym], c);
    s->sym = c;
    if (c == 2) { lzw_ic(w, &s->ic_off, s->ld, (uint32_t)du, 0); s->ld = (uint32_t)du; }
    else if (c == 3) { lzw_raw(w, 32, (uint32_t)off); lzw_raw(w, 32, (uint32_t)(off >> 32)); }
    lzw_ic(w, &s->ic_size, psimp__io_le32(l + 8), psimp__io_le32(t + 8), 0);
    lzw_ic(w, &s->ic_rp, psimp__io_le32(l + 12), psimp__io_le32(t + 12), 0);
    for (i = 0; i < 3; ++i) lzw_ic(w, &s->ic_xyz, psimp__io_le32(l + 16 + 4 * i), psimp__io_le32(t + 16 + 4 * i), (uint32_t)i);
    memcpy(l, t, 28);
}
/* Writes n records (reclen = the format's size + extra) as LAS 1.2 LAZ: chunks of chunk_size
 * points, or variable chunks (chunk_size 0xFFFFFFFF) of 1, 2, ... points in turn up to vmax. */
SAMPLE_UNUSED static int laz_write(sb *o, int fmt, unsigned extra, const unsigned char *recs, size_t n, uint32_t chunk_size, size_t vmax)
{
    unsigned reclen = laz_item_sizes[fmt] + extra, ni = 0, it[5][2], i;
    unsigned char vlr[34 + 30];
    size_t start = o->n, data, pos = 0, nch = 0, k, chunk_n = 1;
    uint64_t sizes[4096], counts[4096];
    psimp__laz z;
    sb hdr = {0, 0, 0};
    double sc = 0.001, of = 0.0;
    it[ni][0] = 6; it[ni++][1] = 20;
    if (fmt == 1 || fmt >= 3) { it[ni][0] = 7; it[ni++][1] = 8; }
    if (fmt == 2 || fmt == 3 || fmt == 5) { it[ni][0] = 8; it[ni++][1] = 6; }
    if (fmt >= 4) { it[ni][0] = 9; it[ni++][1] = 29; }
    if (extra) { it[ni][0] = 0; it[ni++][1] = extra; }
    memset(vlr, 0, sizeof(vlr));
    vlr[0] = 2; vlr[4] = 2; vlr[5] = 2;
    laz_set32(vlr + 12, chunk_size);
    laz_set64(vlr + 16, ~(uint64_t)0); laz_set64(vlr + 24, ~(uint64_t)0);
    vlr[32] = (unsigned char)ni;
    for (i = 0; i < ni; ++i) {
        vlr[34 + 6 * i] = (unsigned char)it[i][0];
        vlr[34 + 6 * i + 2] = (unsigned char)it[i][1]; vlr[34 + 6 * i + 3] = (unsigned char)(it[i][1] >> 8);
        vlr[34 + 6 * i + 4] = (unsigned char)(it[i][0] == 9 ? 1 : 2);
    }
    sb_put(&hdr, "LASF", 4);
    sb_zero(&hdr, 20);
    { unsigned char v[2] = {1, 2}; sb_put(&hdr, v, 2); }
    sb_zero(&hdr, 64);
    sb_u16(&hdr, 1); sb_u16(&hdr, 2026); sb_u16(&hdr, 227);
    sb_u32(&hdr, (uint32_t)(227 + 54 + 34 + 6 * ni));
    sb_u32(&hdr, 1);
    { unsigned char f = (unsigned char)(fmt | 0x80); sb_put(&hdr, &f, 1); }
    sb_u16(&hdr, reclen);
    sb_u32(&hdr, (uint32_t)n);
    sb_zero(&hdr, 20);
    sb_f64(&hdr, sc); sb_f64(&hdr, sc); sb_f64(&hdr, sc);
    sb_f64(&hdr, of); sb_f64(&hdr, of); sb_f64(&hdr, of);
    sb_zero(&hdr, 48);
    sb_u16(&hdr, 0);
    sb_put(&hdr, "laszip encoded\0\0", 16);
    sb_u16(&hdr, 22204); sb_u16(&hdr, 34 + 6 * ni);
    sb_zero(&hdr, 32);
    sb_put(&hdr, vlr, 34 + 6 * ni);
    sb_put(o, hdr.p, hdr.n);
    data = o->n;
    sb_zero(o, 8);
    memset(&z, 0, sizeof(z));
    if (psimp__laz_setup(&z, vlr, 34 + 6 * ni, 0, (unsigned)fmt, reclen, NULL)) { sb_free(&hdr); psimp__laz_free(&z); return 0; }
    while (pos < n) {
        size_t cn = chunk_size == 0xFFFFFFFFu ? chunk_n : chunk_size, c0 = o->n;
        lzw w;
        if (cn > n - pos) cn = n - pos;
        if (nch == 4096) { psimp__laz_free(&z); sb_free(&hdr); return 0; }
        sb_put(o, recs + pos * reclen, reclen);
        psimp__laz_chunk_init(&z, recs + pos * reclen);
        lzw_init(&w, o);
        for (k = 1; k < cn; ++k) {
            const unsigned char *r = recs + (pos + k) * reclen;
            for (i = 0; i < z.nitems; ++i) {
                const unsigned char *q = r + z.off[i];
                switch (z.type[i]) {
                case 6: laz_enc_p10(&w, z.p10, q); break;
                case 7: laz_enc_gps(&w, z.gps, q); break;
                case 8: laz_enc_rgb(&w, z.rgb, q); break;
                case 9: laz_enc_wp(&w, z.wp, q); break;
                default: laz_enc_byte(&w, z.byt, q); break;
                }
            }
        }
        lzw_done(&w);
        sizes[nch] = o->n - c0;
        counts[nch++] = cn;
        pos += cn;
        chunk_n = chunk_n % (vmax ? vmax : 1) + 1;
    }
    laz_set64(o->p + data, o->n - start);
    laz_put_table(o, nch, sizes, chunk_size == 0xFFFFFFFFu ? counts : NULL);
    psimp__laz_free(&z);
    sb_free(&hdr);
    return 1;
}
/* n plausible random records of format fmt with `extra` bytes (seeded: the same every run). */
SAMPLE_UNUSED static unsigned char *laz_random_records(int fmt, unsigned extra, size_t n, uint64_t seed)
{
    unsigned reclen = laz_item_sizes[fmt] + extra;
    unsigned char *r = (unsigned char *)calloc(n ? n : 1, reclen);
    uint64_t st = seed * 2654435761u + 1;
    int32_t x = 1000, y = -5000, zz = 300;
    uint64_t t = 0x41D0000000000000ull, off = 1000;
    size_t i, k;
#define LAZ_RND() (st ^= st << 13, st ^= st >> 7, st ^= st << 17, st)
    for (i = 0; i < n && r; ++i) {
        unsigned char *p = r + i * reclen;
        unsigned nr = (unsigned)(LAZ_RND() % 5) + 1, rn = (unsigned)(LAZ_RND() % nr) + 1;
        x += (int32_t)(LAZ_RND() % 2001) - 1000; y += (int32_t)(LAZ_RND() % 41) - 20; zz += (int32_t)(LAZ_RND() % 301) - 150;
        if (LAZ_RND() % 50 == 0) x += 1 << 20;
        laz_set32(p, (uint32_t)x); laz_set32(p + 4, (uint32_t)y); laz_set32(p + 8, (uint32_t)zz);
        psimp__laz_put16(p + 12, (unsigned)(LAZ_RND() % 4096));
        p[14] = (unsigned char)(rn | (nr << 3) | ((LAZ_RND() & 3u) << 6));
        p[15] = (unsigned char)(LAZ_RND() % 4 == 0 ? LAZ_RND() % 32 : 2);
        p[16] = (unsigned char)(LAZ_RND() % 61 - 30);
        p[17] = (unsigned char)(LAZ_RND() % 3);
        psimp__laz_put16(p + 18, (unsigned)(i / 100));
        k = 20;
        if (fmt == 1 || fmt >= 3) {
            uint64_t j = LAZ_RND() % 100;
            t += j < 60 ? 1000 : j < 80 ? 0 : j < 95 ? LAZ_RND() % 100000 : (LAZ_RND() << 20);
            laz_set64(p + k, t);
            k += 8;
        }
        if (fmt == 2 || fmt == 3 || fmt == 5) {
            unsigned g = (unsigned)(LAZ_RND() % 65536);
            psimp__laz_put16(p + k, g); psimp__laz_put16(p + k + 2, LAZ_RND() % 3 ? g : (unsigned)(LAZ_RND() % 65536));
            psimp__laz_put16(p + k + 4, (unsigned)(LAZ_RND() % 65536));
            k += 6;
        }
        if (fmt >= 4) {
            uint64_t j = LAZ_RND() % 4;
            p[k] = (unsigned char)(LAZ_RND() % 3);
            off = j == 0 ? off : j == 1 ? off + 256 : j == 2 ? off + LAZ_RND() % 5000 : (LAZ_RND() << 24);
            laz_set64(p + k + 1, off);
            laz_set32(p + k + 9, 256);
            laz_set32(p + k + 13, (uint32_t)LAZ_RND());
            laz_set32(p + k + 17, (uint32_t)LAZ_RND() % 1000); laz_set32(p + k + 21, 7u); laz_set32(p + k + 25, (uint32_t)LAZ_RND());
            k += 29;
        }
        for (; k < reclen; ++k) p[k] = (unsigned char)(k + (LAZ_RND() % 2 ? 0 : LAZ_RND()));
    }
#undef LAZ_RND
    return r;
}
#endif
