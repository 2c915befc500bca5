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
    if (sym == m->n - 1) { x = m->dist[sym] * (w->length >> PSIMP__LAZ_DM_SHIFT); w->base += x; w->length -= x; }
    else {
        w->length >>= PSIMP__LAZ_DM_SHIFT;
        x = m->dist[sym] * w->length;
        w->base += x;
        w->length = m->dist[sym + 1] * w->length - x;
    }
    if (b0 > w->base) lzw_carry(w);
    if (w->length < PSIMP__LAZ_MINLEN) lzw_renorm(w);
    ++m->cnt[sym];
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
#endif
