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
static void laz_enc_rgb_core(lzw *w, psimp__laz_model *used, psimp__laz_model *dm, unsigned *l, const unsigned char *rec)
{
    unsigned c[3], i;
    int diff, d2;
    for (i = 0; i < 3; ++i) c[i] = psimp__laz_le16(rec + 2 * i);
    lzw_sym(w, used, 127);
    lzw_sym(w, &dm[0], (c[0] - l[0]) & 255u);
    lzw_sym(w, &dm[1], ((c[0] >> 8) - (l[0] >> 8)) & 255u);
    diff = (int)(c[0] & 255u) - (int)(l[0] & 255u);
    lzw_sym(w, &dm[2], (unsigned)((int)(c[1] & 255u) - psimp__laz_clamp(diff + (int)(l[1] & 255u))) & 255u);
    d2 = (diff + ((int)(c[1] & 255u) - (int)(l[1] & 255u))) / 2;
    lzw_sym(w, &dm[4], (unsigned)((int)(c[2] & 255u) - psimp__laz_clamp(d2 + (int)(l[2] & 255u))) & 255u);
    diff = (int)(c[0] >> 8) - (int)(l[0] >> 8);
    lzw_sym(w, &dm[3], (unsigned)((int)(c[1] >> 8) - psimp__laz_clamp(diff + (int)(l[1] >> 8))) & 255u);
    d2 = (diff + ((int)(c[1] >> 8) - (int)(l[1] >> 8))) / 2;
    lzw_sym(w, &dm[5], (unsigned)((int)(c[2] >> 8) - psimp__laz_clamp(d2 + (int)(l[2] >> 8))) & 255u);
    for (i = 0; i < 3; ++i) l[i] = c[i];
}
static void laz_enc_rgb(lzw *w, psimp__laz_rgb *s, const unsigned char *rec) { laz_enc_rgb_core(w, &s->used, s->d, s->last, rec); }
static void laz_enc_byte(lzw *w, psimp__laz_byte *s, const unsigned char *rec)
{
    unsigned i;
    for (i = 0; i < s->n; ++i) { lzw_sym(w, &s->m[i], (unsigned char)(rec[i] - s->last[i])); s->last[i] = rec[i]; }
}
static void laz_enc_wp_core(lzw *w, psimp__laz_wp *s, unsigned char *l, const unsigned char *rec)
{
    const unsigned char *t = rec + 1;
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
static void laz_enc_wp(lzw *w, psimp__laz_wp *s, const unsigned char *rec) { laz_enc_wp_core(w, s, s->last, rec); }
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
/* ---- a LAZ 1.4 writer (point formats 6-10, layered, extra bytes), for round trips ----
 * The mirror of the library's layered decoder, sharing its state structs. It codes every field it
 * meets (all colour bytes, both near infrared bytes, gps time as a 32-bit difference or in full)
 * and drops a layer whose field never changes in a chunk, as LASzip does. It proves that encoder
 * and decoder agree with each other, not that either agrees with LASzip. */
static const unsigned laz14_rgb_sizes[11] = {0, 0, 0, 0, 0, 0, 0, 6, 8, 0, 8};
static void laz_enc_gps3(lzw *w, psimp__laz_gps *s, uint64_t t)
{
    unsigned L = s->last;
    uint64_t du = t - s->lt[L];
    int fits = (int64_t)du >= -(int64_t)0x7FFFFFFF && (int64_t)du <= 0x7FFFFFFF;
    int32_t d = fits ? psimp__laz_i32((uint32_t)du) : 0;
    if (s->ld[L] == 0) {
        if (fits) { lzw_sym(w, &s->zero, 0); lzw_ic(w, &s->ic, 0, (uint32_t)d, 0); s->ld[L] = d; s->lt[L] = t; s->mec[L] = 0; return; }
        lzw_sym(w, &s->zero, 1);
    } else {
        if (fits) { lzw_sym(w, &s->multi, 1); lzw_ic(w, &s->ic, (uint32_t)s->ld[L], (uint32_t)d, 1); s->lt[L] = t; s->mec[L] = 0; return; }
        lzw_sym(w, &s->multi, PSIMP__LAZ_GPS3_FULL);
    }
    lzw_ic(w, &s->ic, (uint32_t)(s->lt[L] >> 32), (uint32_t)(t >> 32), 8);
    lzw_raw(w, 32, (uint32_t)t);
    s->next = (s->next + 1) & 3u;
    s->lt[s->next] = t;
    s->last = s->next;
    s->ld[s->last] = 0;
    s->mec[s->last] = 0;
}
/* w: point14's nine layer writers, chg: which layers saw a change. */
static void laz_enc_p14(psimp__laz_p14 *s, lzw *w, unsigned char *chg, const unsigned char *rec)
{
    psimp__laz_p14c *c = s->c[s->cur], *oc = c;
    unsigned char *l = c->last;
    unsigned lr = l[14] & 15u, ln = l[14] >> 4, k = (rec[15] >> 4) & 3u, cv = 0, n = rec[14] >> 4, r = rec[14] & 15u;
    unsigned m, lv, cpr, gc, i, f, lf;
    psimp__laz_model *chm = &c->changed[(lr == 1) + (lr >= ln ? 2u : 0u) + (c->gps_change ? 4u : 0u)];
    uint32_t d, kb;
    if (k != s->cur) {
        cv |= 64;
        if (!(s->used & (1u << k))) psimp__laz_p14_start(NULL, s, k, l);
        c = s->c[k];
        l = c->last;
        l[15] = (unsigned char)((l[15] & 0xCFu) | (k << 4));
    }
    lr = l[14] & 15u; ln = l[14] >> 4;
    if (psimp__laz_le16(rec + 20) != psimp__laz_le16(l + 20)) cv |= 32;
    if (psimp__io_le64(rec + 22) != psimp__io_le64(l + 22)) cv |= 16;
    if (psimp__laz_le16(rec + 18) != psimp__laz_le16(l + 18)) cv |= 8;
    if (n != ln) cv |= 4;
    if (r == ((lr + 1) & 15u)) cv |= 1;
    else if (r == ((lr + 15) & 15u)) cv |= 2;
    else if (r != lr) cv |= 3;
    lzw_sym(&w[0], chm, cv);
    if (cv & 64) { lzw_sym(&w[0], &oc->scanner, (k - s->cur - 1) & 3u); s->cur = k; }
    gc = (cv >> 4) & 1u;
    if (cv & 4) lzw_sym(&w[0], psimp__laz_lazy(NULL, &c->nret[ln], 16, c->gen), n);
    if ((cv & 3) == 3) {
        if (gc) lzw_sym(&w[0], psimp__laz_lazy(NULL, &c->rnum[lr], 16, c->gen), r);
        else lzw_sym(&w[0], &c->rn_same, (r - lr - 2) & 15u);
    }
    l[14] = rec[14];
    m = psimp__laz_rmap14[n][r]; lv = psimp__laz_rlevel14[n][r];
    cpr = (r == 1) + (r >= n ? 2u : 0u);
    i = (m << 1) | gc;
    d = psimp__io_le32(rec) - psimp__io_le32(l);
    lzw_ic(&w[0], &c->ic_dx, (uint32_t)c->mx[i].v[2], d, n == 1);
    psimp__laz_med5_add(&c->mx[i], psimp__laz_i32(d));
    kb = c->ic_dx.k;
    d = psimp__io_le32(rec + 4) - psimp__io_le32(l + 4);
    lzw_ic(&w[0], &c->ic_dy, (uint32_t)c->my[i].v[2], d, (n == 1) + (kb < 20 ? kb & ~1u : 20));
    psimp__laz_med5_add(&c->my[i], psimp__laz_i32(d));
    memcpy(l, rec, 8);
    chg[0] = 1;
    kb = (c->ic_dx.k + c->ic_dy.k) / 2;
    d = psimp__io_le32(rec + 8);
    chg[1] |= d != psimp__io_le32(l + 8);
    lzw_ic(&w[1], &c->ic_z, c->lz[lv], d, (n == 1) + (kb < 18 ? kb & ~1u : 18));
    c->lz[lv] = d;
    chg[2] |= rec[16] != l[16];
    lzw_sym(&w[2], psimp__laz_lazy(NULL, &c->cls[((l[16] & 0x1Fu) << 1) + (cpr == 3)], 256, c->gen), rec[16]);
    lf = ((l[15] >> 7) << 5) | (((l[15] >> 6) & 1u) << 4) | (l[15] & 15u);
    f = ((rec[15] >> 7) << 5) | (((rec[15] >> 6) & 1u) << 4) | (rec[15] & 15u);
    chg[3] |= f != lf;
    lzw_sym(&w[3], psimp__laz_lazy(NULL, &c->flg[lf], 64, c->gen), f);
    {
        unsigned j = (cpr << 1) | gc, v = psimp__laz_le16(rec + 12);
        chg[4] |= v != psimp__laz_le16(l + 12);
        lzw_ic(&w[4], &c->ic_int, c->lint[j], v, cpr);
        c->lint[j] = (uint16_t)v;
    }
    if (cv & 8) { chg[5] = 1; lzw_ic(&w[5], &c->ic_angle, psimp__laz_le16(l + 18), psimp__laz_le16(rec + 18), gc); }
    chg[6] |= rec[17] != l[17];
    lzw_sym(&w[6], psimp__laz_lazy(NULL, &c->usr[l[17] >> 2], 256, c->gen), rec[17]);
    if (cv & 32) { chg[7] = 1; lzw_ic(&w[7], &c->ic_psid, psimp__laz_le16(l + 20), psimp__laz_le16(rec + 20), 0); }
    if (gc) { chg[8] = 1; laz_enc_gps3(&w[8], &c->gps, psimp__io_le64(rec + 22)); }
    memcpy(l, rec, 30);
    c->gps_change = (int)gc;
}
static void laz_enc_rgb14(psimp__laz_rgb14 *s, unsigned k, lzw *w, unsigned char *chg, const unsigned char *rec)
{
    unsigned *l = s->c[s->cur]->last, v;
    psimp__laz_rgbc *c;
    if (k != s->cur) {
        if (!(s->used & (1u << k))) { psimp__laz_rgb14_start(NULL, s, k, l); l = s->c[k]->last; }
        s->cur = k;
    }
    c = s->c[k];
    chg[0] |= psimp__laz_le16(rec) != l[0] || psimp__laz_le16(rec + 2) != l[1] || psimp__laz_le16(rec + 4) != l[2];
    laz_enc_rgb_core(&w[0], &c->used, c->d, l, rec);
    if (!s->nir) return;
    v = psimp__laz_le16(rec + 6);
    chg[1] |= v != l[3];
    lzw_sym(&w[1], &c->nused, 3);
    lzw_sym(&w[1], &c->nd[0], ((v & 255u) - (l[3] & 255u)) & 255u);
    lzw_sym(&w[1], &c->nd[1], ((v >> 8) - (l[3] >> 8)) & 255u);
    l[3] = v;
}
static void laz_enc_byte14(psimp__laz_byte14 *s, unsigned k, lzw *w, unsigned char *chg, const unsigned char *rec)
{
    unsigned char *l = s->c[s->cur]->last;
    unsigned i;
    if (k != s->cur) {
        if (!(s->used & (1u << k))) { psimp__laz_byte14_start(NULL, s, k, l); l = s->c[k]->last; }
        s->cur = k;
    }
    for (i = 0; i < s->n; ++i) {
        chg[i] |= rec[i] != l[i];
        lzw_sym(&w[i], &s->c[k]->m[i], (unsigned char)(rec[i] - l[i]));
        l[i] = rec[i];
    }
}
/* prev: the record before (an empty layer repeats its wave packet). */
static void laz_enc_wp14(psimp__laz_wp14 *s, unsigned k, lzw *w, unsigned char *chg, const unsigned char *rec, const unsigned char *prev)
{
    unsigned char *l = s->c[s->cur]->last;
    if (k != s->cur) {
        if (!(s->used & (1u << k))) {
            unsigned char tmp[29];
            tmp[0] = 0;
            memcpy(tmp + 1, l, 28);
            psimp__laz_wp14_start(NULL, s, k, tmp);
            l = s->c[k]->last;
        }
        s->cur = k;
    }
    chg[0] |= memcmp(rec, prev, 29) != 0;
    laz_enc_wp_core(&w[0], s->c[k], l, rec);
}
/* Writes n records of point format fmt (6-10) with `extra` bytes as LAS 1.4 LAZ: chunks of
 * chunk_size points, or variable chunks (0xFFFFFFFF) of 1, 2, ... points in turn up to vmax.
 * version: the items' version (3 or 4). */
SAMPLE_UNUSED static int laz_write14(sb *o, int fmt, unsigned extra, const unsigned char *recs, size_t n, uint32_t chunk_size,
                                     size_t vmax, unsigned version)
{
    unsigned rgb = laz14_rgb_sizes[fmt], wp = fmt == 9 || fmt == 10, reclen = 30 + rgb + 29 * wp + extra, ni = 0, it[4][2], i, k;
    unsigned char vlr[34 + 24];
    size_t start = o->n, data, pos = 0, nch = 0, j, chunk_n = 1;
    uint64_t sizes[4096], counts[4096];
    psimp__laz z;
    sb hdr = {0, 0, 0};
    it[ni][0] = 10; it[ni++][1] = 30;
    if (rgb) { it[ni][0] = rgb == 6 ? 11 : 12; it[ni++][1] = rgb; }
    if (wp) { it[ni][0] = 13; it[ni++][1] = 29; }
    if (extra) { it[ni][0] = 14; it[ni++][1] = extra; }
    memset(vlr, 0, sizeof(vlr));
    vlr[0] = 3; vlr[4] = 3; vlr[5] = 4;
    laz_set32(vlr + 12, chunk_size);
    laz_set64(vlr + 16, ~(uint64_t)0); laz_set64(vlr + 24, ~(uint64_t)0);
    vlr[32] = (unsigned char)ni;
    for (i = 0; i < ni; ++i) {
        vlr[34 + 6 * i] = (unsigned char)it[i][0];
        vlr[34 + 6 * i + 2] = (unsigned char)it[i][1]; vlr[34 + 6 * i + 3] = (unsigned char)(it[i][1] >> 8);
        vlr[34 + 6 * i + 4] = (unsigned char)version;
    }
    sb_put(&hdr, "LASF", 4);
    sb_zero(&hdr, 20);
    { unsigned char v[2] = {1, 4}; sb_put(&hdr, v, 2); }
    sb_zero(&hdr, 64);
    sb_u16(&hdr, 1); sb_u16(&hdr, 2026); sb_u16(&hdr, 375);
    sb_u32(&hdr, (uint32_t)(375 + 54 + 34 + 6 * ni));
    sb_u32(&hdr, 1);
    { unsigned char f = (unsigned char)(fmt | 0x80); sb_put(&hdr, &f, 1); }
    sb_u16(&hdr, reclen);
    sb_u32(&hdr, 0); /* the legacy count: 0 for formats 6-10, the 64-bit one counts */
    sb_zero(&hdr, 20);
    sb_f64(&hdr, 0.001); sb_f64(&hdr, 0.001); sb_f64(&hdr, 0.001);
    sb_f64(&hdr, 0.0); sb_f64(&hdr, 0.0); sb_f64(&hdr, 0.0);
    sb_zero(&hdr, 48 + 20);
    { unsigned char c8[8]; laz_set64(c8, (uint64_t)n); sb_put(&hdr, c8, 8); }
    sb_zero(&hdr, 120);
    sb_u16(&hdr, 0);
    sb_put(&hdr, "laszip encoded\0\0", 16);
    sb_u16(&hdr, 22204); sb_u16(&hdr, 34 + 6 * ni);
    sb_zero(&hdr, 32);
    sb_put(&hdr, vlr, 34 + 6 * ni);
    sb_put(o, hdr.p, hdr.n);
    sb_free(&hdr);
    data = o->n;
    sb_zero(o, 8);
    memset(&z, 0, sizeof(z));
    if (psimp__laz_setup(&z, vlr, 34 + 6 * ni, 0, (unsigned)fmt, reclen, NULL)) { psimp__laz_free(&z); return 0; }
    while (pos < n) {
        size_t cn = chunk_size == 0xFFFFFFFFu ? chunk_n : chunk_size, c0 = o->n;
        sb *lb = (sb *)calloc(z.nlay, sizeof(sb));
        lzw *w = (lzw *)calloc(z.nlay, sizeof(lzw));
        unsigned char *chg = (unsigned char *)calloc(z.nlay, 1), cnt[4], *first = (unsigned char *)malloc(reclen);
        if (!lb || !w || !chg || !first || nch == 4096) { free(lb); free(w); free(chg); free(first); psimp__laz_free(&z); return 0; }
        if (cn > n - pos) cn = n - pos;
        memcpy(first, recs + pos * reclen, reclen);
        sb_put(o, first, reclen);
        if (psimp__laz14_start(&z, first) != PSIMP_OK) { free(lb); free(w); free(chg); free(first); psimp__laz_free(&z); return 0; }
        for (k = 0; k < z.nlay; ++k) lzw_init(&w[k], &lb[k]);
        for (j = 1; j < cn; ++j) {
            const unsigned char *r = recs + (pos + j) * reclen;
            unsigned ch;
            laz_enc_p14(z.p14, w, chg, r);
            ch = z.p14->cur;
            for (i = 1; i < z.nitems; ++i) {
                const unsigned char *q = r + z.off[i];
                unsigned b = z.lbase[i];
                switch (z.type[i]) {
                case 11: case 12: laz_enc_rgb14(z.rgb14, ch, w + b, chg + b, q); break;
                case 13: laz_enc_wp14(z.wp14, ch, w + b, chg + b, q, q - reclen); break;
                default: laz_enc_byte14(z.byt14, ch, w + b, chg + b, q); break;
                }
            }
        }
        laz_set32(cnt, (uint32_t)cn);
        sb_put(o, cnt, 4);
        for (k = 0; k < z.nlay; ++k) {
            if (chg[k]) lzw_done(&w[k]);
            else lb[k].n = 0;
            sb_u32(o, (uint32_t)lb[k].n);
        }
        for (k = 0; k < z.nlay; ++k) { sb_put(o, lb[k].p, lb[k].n); sb_free(&lb[k]); }
        free(lb); free(w); free(chg); free(first);
        sizes[nch] = o->n - c0;
        counts[nch++] = cn;
        pos += cn;
        chunk_n = chunk_n % (vmax ? vmax : 1) + 1;
    }
    laz_set64(o->p + data, o->n - start);
    laz_put_table(o, nch, sizes, chunk_size == 0xFFFFFFFFu ? counts : NULL);
    psimp__laz_free(&z);
    return 1;
}

/* n plausible random records of point format fmt (6-10) with `extra` bytes (seeded). Bits of
 * `still` hold fields constant (1 z, 2 classification, 4 flags, 8 intensity, 16 scan angle,
 * 32 user data, 64 point source, 128 gps time, 256 colour, 512 wave packet, 1024 extra bytes,
 * 2048 one scanner channel), so that their layers come out empty. */
SAMPLE_UNUSED static unsigned char *laz14_random_records(int fmt, unsigned extra, size_t n, uint64_t seed, unsigned still)
{
    unsigned rgb = laz14_rgb_sizes[fmt], wp = fmt == 9 || fmt == 10, reclen = 30 + rgb + 29 * wp + extra;
    unsigned char *r = (unsigned char *)calloc(n ? n : 1, reclen);
    uint64_t st = seed * 2654435761u + 7;
    int32_t x = 1000, y = -5000, zz = 300;
    uint64_t t = 0x41D0000000000000ull, off = 1000;
    unsigned ch = 0, cls = 2, user = 0, psid = 7, ang = 0, inten = 100;
    size_t i, k;
#define LAZ_RND() (st ^= st << 13, st ^= st >> 7, st ^= st << 17, st)
    for (i = 0; i < n && r; ++i) {
        unsigned char *p = r + i * reclen;
        unsigned nr = (unsigned)(LAZ_RND() % 7) + 1, rn = (unsigned)(LAZ_RND() % nr) + 1;
        if (LAZ_RND() % 97 == 0) { nr = (unsigned)(LAZ_RND() % 16); rn = (unsigned)(LAZ_RND() % 16); } /* also invalid pairs */
        x += (int32_t)(LAZ_RND() % 2001) - 1000; y += (int32_t)(LAZ_RND() % 41) - 20;
        if (!(still & 1)) zz += (int32_t)(LAZ_RND() % 301) - 150;
        if (LAZ_RND() % 50 == 0) x += 1 << 20;
        if (!(still & 2048) && LAZ_RND() % 9 == 0) ch = (unsigned)(LAZ_RND() % 4);
        if (!(still & 2) && LAZ_RND() % 4 == 0) cls = (unsigned)(LAZ_RND() % 256);
        if (!(still & 8)) inten = (unsigned)(LAZ_RND() % 3 ? LAZ_RND() % 4096 : inten);
        if (!(still & 16) && LAZ_RND() % 3 == 0) ang = (unsigned)(LAZ_RND() % 65536);
        if (!(still & 32) && LAZ_RND() % 5 == 0) user = (unsigned)(LAZ_RND() % 256);
        if (!(still & 64) && LAZ_RND() % 40 == 0) psid = (unsigned)(LAZ_RND() % 65536);
        if (!(still & 128)) {
            uint64_t j = LAZ_RND() % 100;
            t += j < 60 ? 1000 : j < 80 ? 0 : j < 95 ? LAZ_RND() % 100000 : (LAZ_RND() << 20);
        }
        laz_set32(p, (uint32_t)x); laz_set32(p + 4, (uint32_t)y); laz_set32(p + 8, (uint32_t)zz);
        psimp__laz_put16(p + 12, inten);
        p[14] = (unsigned char)(rn | (nr << 4));
        p[15] = (unsigned char)((ch << 4) | (still & 4 ? 0x41u : (unsigned)(LAZ_RND() % 256) & 0xCFu));
        p[16] = (unsigned char)cls;
        p[17] = (unsigned char)user;
        psimp__laz_put16(p + 18, ang);
        psimp__laz_put16(p + 20, psid);
        laz_set64(p + 22, t);
        k = 30;
        if (rgb) {
            unsigned g = still & 256 ? 1234u : (unsigned)(LAZ_RND() % 65536);
            psimp__laz_put16(p + k, g);
            psimp__laz_put16(p + k + 2, still & 256 ? g : LAZ_RND() % 3 ? g : (unsigned)(LAZ_RND() % 65536));
            psimp__laz_put16(p + k + 4, still & 256 ? g : (unsigned)(LAZ_RND() % 65536));
            if (rgb == 8) psimp__laz_put16(p + k + 6, still & 256 ? 77u : (unsigned)(LAZ_RND() % 65536));
            k += rgb;
        }
        if (wp) {
            uint64_t j = LAZ_RND() % 4;
            if (!(still & 512)) off = j == 0 ? off : j == 1 ? off + 256 : j == 2 ? off + LAZ_RND() % 5000 : (LAZ_RND() << 24);
            p[k] = (unsigned char)(still & 512 ? 1 : LAZ_RND() % 3);
            laz_set64(p + k + 1, off);
            laz_set32(p + k + 9, 256);
            laz_set32(p + k + 13, still & 512 ? 5u : (uint32_t)LAZ_RND());
            laz_set32(p + k + 17, still & 512 ? 6u : (uint32_t)LAZ_RND() % 1000); laz_set32(p + k + 21, 7u);
            laz_set32(p + k + 25, still & 512 ? 8u : (uint32_t)LAZ_RND());
            k += 29;
        }
        for (; k < reclen; ++k) p[k] = (unsigned char)(still & 1024 ? k : k + (LAZ_RND() % 2 ? 0 : LAZ_RND()));
    }
#undef LAZ_RND
    return r;
}

#endif
