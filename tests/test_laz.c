/* tests/test_laz.c - the LAZ reader (>>io): conformance on a real LASzip file, chunk-table
 * variants, bad input, allocation failures.
 * Fixture: tests/data/autzen_trim.laz (PDAL sample data, point format 3, 110,000 points in three
 * fixed chunks of 50,000; see tests/data/README.md). Its records must hash to the value computed
 * once from the uncompressed autzen_trim.las. The variants (variable chunks, a LAS 1.4 header with
 * the 64-bit count only, the table offset at the end, prefixes, two chunks, lying tables) are
 * built from its bytes by re-encoding the chunk table (tests/fuzz/laz_samples.h); the re-encoder
 * is checked to reproduce the file's own table. Round trips through the test writer cover the
 * other point formats and extra bytes (self-consistency only, not conformance). */
#include "test.h"
static size_t io_max_alloc;
static void *io_malloc(void *ctx, size_t n) { if (n > io_max_alloc) io_max_alloc = n; return test_malloc(ctx, n); }
static void *io_realloc(void *ctx, void *p, size_t o, size_t n) { if (n > io_max_alloc) io_max_alloc = n; return test_realloc(ctx, p, o, n); }
#undef POLYSIMP_MALLOC
#undef POLYSIMP_REALLOC
#define POLYSIMP_MALLOC(ctx, size) io_malloc((ctx), (size))
#define POLYSIMP_REALLOC(ctx, ptr, old_size, new_size) io_realloc((ctx), (ptr), (old_size), (new_size))
/* small read chunks: the file reader refills, grows its window for a chunk and seeks */
#define PSIMP__IO_CHUNK ((size_t)1000)
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "fuzz/io_samples.h"
#include "fuzz/laz_samples.h"

/* FNV-1a 64 of the 110,000 point records of autzen_trim.las (3,740,000 bytes). */
#define AUTZEN_RECORDS_FNV 0x77ffea0676ab2716ull
#define AUTZEN_POINTS 110000u

static sb autzen;      /* the fixture's bytes */
static laz_layout AL;  /* and its layout */

static const char *tmp_dir = "build";
static char tmp_buf[256];
static const char *tmp_path(const char *name)
{
    snprintf(tmp_buf, sizeof(tmp_buf), "%s/test_laz_%s", tmp_dir, name);
    return tmp_buf;
}
static int write_file(const char *path, const void *data, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    if (n && fwrite(data, 1, n, f) != n) { fclose(f); return 0; }
    return fclose(f) == 0;
}
static int load_fixture(void)
{
    static const char *const where[3] = {"tests/data/autzen_trim.laz", "../tests/data/autzen_trim.laz", "data/autzen_trim.laz"};
    unsigned char buf[65536];
    size_t got;
    int i;
    FILE *f = NULL;
    for (i = 0; i < 3 && !f; ++i) f = fopen(where[i], "rb");
    if (!f) return 0;
    while ((got = fread(buf, 1, sizeof(buf), f)) > 0) sb_put(&autzen, buf, got);
    fclose(f);
    { FILE *p = fopen(tmp_path("probe"), "wb"); if (p) { fclose(p); remove(tmp_path("probe")); } else tmp_dir = "/tmp"; }
    return laz_parse(autzen.p, autzen.n, &AL);
}

/* Decodes the records of a LAZ buffer through the reader's own path, hashing them. */
typedef struct rec_hash { uint64_t h; size_t n, reclen, stop; } rec_hash;
static psimp_result hash_visit(void *user, const unsigned char *rec)
{
    rec_hash *c = (rec_hash *)user;
    size_t k;
    if (c->n < c->stop)
        for (k = 0; k < c->reclen; ++k) c->h = (c->h ^ rec[k]) * 1099511628211ull;
    c->n++;
    return PSIMP_OK;
}
static psimp_result decode_hash(const unsigned char *p, size_t n, rec_hash *c, psimp_diag *d)
{
    psimp__io_src s;
    psimp__io_las_info li;
    psimp__laz z;
    psimp_result r;
    memset(&li, 0, sizeof(li));
    memset(&z, 0, sizeof(z));
    c->h = 14695981039346656037ull;
    c->n = 0;
    if (!c->stop) c->stop = (size_t)-1;
    psimp__io_src_memory(&s, p, n, NULL);
    r = psimp__io_las_header(&s, &li, d);
    c->reclen = li.reclen;
    if (!r) r = psimp__io_laz_open(&s, &li, &z, d);
    if (!r) r = psimp__laz_read(&s, &li, &z, hash_visit, c, d);
    psimp__laz_free(&z);
    return r;
}

static void test_laz_conformance(void)
{
    rec_hash c;
    psimp_diag d;
    sb t = {0, 0, 0};
    memset(&c, 0, sizeof(c));
    CHECKM(decode_hash(autzen.p, autzen.n, &c, &d) == PSIMP_OK, "%s", d.message);
    CHECKM(c.n == AUTZEN_POINTS && c.reclen == 34, "%zu records of %zu bytes", c.n, c.reclen);
    CHECKM(c.h == AUTZEN_RECORDS_FNV, "records hash to %016llx", (unsigned long long)c.h);
    /* the re-encoder of the variants writes the table LASzip wrote */
    CHECK(AL.nch == 3 && AL.chunk_size == 50000 && AL.table + 8 < autzen.n);
    laz_put_table(&t, AL.nch, AL.sizes, NULL);
    CHECK(t.n == autzen.n - AL.table && memcmp(t.p, autzen.p + AL.table, t.n) == 0);
    sb_free(&t);
}

/* psimp_pointcloud_load of the .laz against read_memory and against the records themselves. */
static void test_laz_load(void)
{
    psimp_pointcloud a, b;
    psimp_diag d;
    psimp_read_options o = psimp_read_options_default();
    const unsigned char *r0 = autzen.p + AL.first; /* the raw first record */
    double sx, ox;
    size_t i, ground = 0;
    CHECK(write_file(tmp_path("autzen.LAZ"), autzen.p, autzen.n));
    CHECKM(psimp_pointcloud_load(tmp_path("autzen.LAZ"), NULL, &a, &d) == PSIMP_OK, "%s", d.message);
    CHECKM(psimp_pointcloud_read_memory(autzen.p, autzen.n, PSIMP_FORMAT_AUTO, NULL, &b, &d) == PSIMP_OK, "%s", d.message);
    CHECK(a.count == AUTZEN_POINTS && b.count == AUTZEN_POINTS && a.classification && a.returns);
    /* its GeoTIFF keys say international feet (ProjLinearUnitsGeoKey 9002), no vertical unit */
    CHECKM(a.unit_metres == 0.3048 && b.unit_metres == 0.3048 && a.z_unit_metres == 0.0, "units %g %g %g", a.unit_metres,
           b.unit_metres, a.z_unit_metres);
    if (a.count == AUTZEN_POINTS && b.count == AUTZEN_POINTS) {
        CHECK(memcmp(a.xyz, b.xyz, 3 * a.count * sizeof(double)) == 0);
        CHECK(memcmp(a.classification, b.classification, a.count) == 0 && memcmp(a.returns, b.returns, a.count) == 0);
        memcpy(&sx, autzen.p + 131, 8);
        memcpy(&ox, autzen.p + 155, 8);
        CHECK(a.xyz[0] == psimp__io_le32s(r0) * sx + ox);
        CHECK(a.classification[0] == (r0[15] & 31u));
        CHECK(a.returns[0] == ((r0[14] & 7u) | ((r0[14] & 0x38u) << 1)));
        for (i = 0; i < a.count; ++i) {
            ground += a.classification[i] == 2;
            CHECK((a.returns[i] & 15u) >= 1 && (a.returns[i] & 15u) <= (a.returns[i] >> 4));
        }
    }
    psimp_pointcloud_free(&b);
    psimp_read_options_drop_las_class(&o, 2);
    CHECK(psimp_pointcloud_load(tmp_path("autzen.LAZ"), &o, &b, &d) == PSIMP_OK);
    CHECKM(ground > 0 && b.count == a.count - ground, "%zu ground of %zu, %zu kept", ground, a.count, b.count);
    psimp_pointcloud_free(&a);
    psimp_pointcloud_free(&b);
    remove(tmp_path("autzen.LAZ"));
}

/* The same chunks under other tables: each must decode to the same records. */
static void test_laz_variants(void)
{
    uint64_t counts[3] = {50000, 50000, 10000};
    size_t data = AL.table - AL.first;
    int v;
    for (v = 0; v < 4; ++v) {
        sb o = {0, 0, 0};
        rec_hash c;
        psimp_diag d;
        psimp_pointcloud a, b;
        memset(&c, 0, sizeof(c));
        laz_rebuild(&o, autzen.p, &AL, AUTZEN_POINTS, v & 1 ? 0xFFFFFFFFu : 50000u, autzen.p + AL.first, data, 3, AL.sizes,
                    counts, v >= 2);
        CHECKM(decode_hash(o.p, o.n, &c, &d) == PSIMP_OK, "variant %d: %s", v, d.message);
        CHECKM(c.n == AUTZEN_POINTS && c.h == AUTZEN_RECORDS_FNV, "variant %d: %zu records", v, c.n);
        CHECK(write_file(tmp_path("v.laz"), o.p, o.n));
        CHECKM(psimp_pointcloud_load(tmp_path("v.laz"), NULL, &a, &d) == PSIMP_OK, "variant %d from a file: %s", v, d.message);
        CHECK(psimp_pointcloud_read_memory(o.p, o.n, PSIMP_FORMAT_LAS, NULL, &b, &d) == PSIMP_OK);
        CHECK(a.count == AUTZEN_POINTS && b.count == a.count && memcmp(a.xyz, b.xyz, 3 * a.count * sizeof(double)) == 0);
        psimp_pointcloud_free(&a);
        psimp_pointcloud_free(&b);
        sb_free(&o);
    }
    { /* the same file as LAS 1.4: 375-byte header, legacy count 0, the 64-bit count at byte 247 */
        sb o = {0, 0, 0};
        rec_hash c;
        psimp_diag d;
        psimp_pointcloud a;
        sb_put(&o, autzen.p, 227);
        o.p[25] = 4;
        o.p[94] = 375 & 255; o.p[95] = 375 >> 8;
        laz_set32(o.p + 96, (uint32_t)(AL.data + 148));
        laz_set32(o.p + 107, 0);
        sb_zero(&o, 148);
        laz_set64(o.p + 247, AUTZEN_POINTS);
        sb_put(&o, autzen.p + 227, autzen.n - 227);
        laz_set64(o.p + AL.data + 148, AL.table + 148);
        memset(&c, 0, sizeof(c));
        CHECKM(decode_hash(o.p, o.n, &c, &d) == PSIMP_OK, "LAS 1.4: %s", d.message);
        CHECK(c.n == AUTZEN_POINTS && c.h == AUTZEN_RECORDS_FNV);
        CHECK(psimp_pointcloud_read_memory(o.p, o.n, PSIMP_FORMAT_AUTO, NULL, &a, &d) == PSIMP_OK && a.count == AUTZEN_POINTS);
        psimp_pointcloud_free(&a);
        sb_free(&o);
    }
    { /* a header count below the table's: the first records only */
        sb o = {0, 0, 0};
        rec_hash c, full;
        psimp_diag d;
        memset(&c, 0, sizeof(c));
        memset(&full, 0, sizeof(full));
        full.stop = 60001;
        CHECK(decode_hash(autzen.p, autzen.n, &full, &d) == PSIMP_OK);
        laz_rebuild(&o, autzen.p, &AL, 60001, 50000u, autzen.p + AL.first, data, 3, AL.sizes, NULL, 0);
        CHECKM(decode_hash(o.p, o.n, &c, &d) == PSIMP_OK, "%s", d.message);
        CHECK(c.n == 60001 && c.h == full.h);
        sb_free(&o);
    }
    { /* two chunks that are each the first 40 points of the file's first chunk, fixed and variable */
        size_t u = laz_prefix_bytes(autzen.p, autzen.n, 40);
        uint64_t sz[2], ct[2] = {40, 40};
        sb two = {0, 0, 0}, o = {0, 0, 0};
        rec_hash c, head;
        psimp_diag d;
        memset(&head, 0, sizeof(head));
        head.stop = 40;
        CHECK(u > 34 && decode_hash(autzen.p, autzen.n, &head, &d) == PSIMP_OK);
        sz[0] = sz[1] = u;
        sb_put(&two, autzen.p + AL.first, u);
        sb_put(&two, autzen.p + AL.first, u);
        for (v = 0; v < 2; ++v) {
            memset(&c, 0, sizeof(c));
            c.stop = 40;
            o.n = 0;
            laz_rebuild(&o, autzen.p, &AL, 80, v ? 0xFFFFFFFFu : 40u, two.p, two.n, 2, sz, ct, 0);
            CHECKM(decode_hash(o.p, o.n, &c, &d) == PSIMP_OK, "%s", d.message);
            CHECK(c.n == 80 && c.h == head.h);
        }
        sb_free(&two);
        sb_free(&o);
    }
}

/* A copy of the fixture with a change; expect `want`, a message and (when off_min > 0) a byte
 * offset at or past off_min; no leak (RUN checks), the output zeroed. */
static void bad_case(const char *name, const sb *b, psimp_result want, size_t off_min)
{
    psimp_pointcloud c;
    psimp_diag d;
    psimp_result r = psimp_pointcloud_read_memory(b->p, b->n, PSIMP_FORMAT_AUTO, NULL, &c, &d);
    CHECKM(r == want, "%s: got %d (%s), expected %d", name, (int)r, d.message, (int)want);
    CHECKM(d.message[0] && c.count == 0 && c.xyz == NULL, "%s: no message or output not zeroed", name);
    CHECKM(d.byte_offset >= off_min, "%s: byte offset %zu, expected at least %zu (%s)", name, d.byte_offset, off_min, d.message);
    if (r == PSIMP_OK) psimp_pointcloud_free(&c);
    { /* and from a file, through the seeking reader */
        psimp_diag d2;
        CHECK(write_file(tmp_path("bad.laz"), b->p, b->n));
        r = psimp_pointcloud_load(tmp_path("bad.laz"), NULL, &c, &d2);
        CHECKM(r == want && d2.byte_offset == d.byte_offset, "%s from a file: %d (%s)", name, (int)r, d2.message);
        if (r == PSIMP_OK) psimp_pointcloud_free(&c);
        remove(tmp_path("bad.laz"));
    }
}
static sb fixture_copy(void)
{
    sb b = {0, 0, 0};
    sb_put(&b, autzen.p, autzen.n);
    return b;
}
static sb with_table(const uint64_t *sizes, size_t nch, uint64_t count)
{
    sb o = {0, 0, 0};
    laz_rebuild(&o, autzen.p, &AL, count, 50000u, autzen.p + AL.first, AL.table - AL.first, nch, sizes, NULL, 0);
    return o;
}

static void test_laz_bad_input(void)
{
    size_t vi = AL.vlr + 34; /* the first item */
    sb b;
    uint64_t sz[3];
#define BAD_EDIT(name, edit, want, off) do { b = fixture_copy(); edit; bad_case(name, &b, want, off); sb_free(&b); } while (0)
    BAD_EDIT("truncated inside chunk 0", b.n = AL.first + 1000, PSIMP_ERR_PARSE, AL.data);
    BAD_EDIT("truncated inside chunk 2", b.n = AL.first + (size_t)(AL.sizes[0] + AL.sizes[1]) + 500, PSIMP_ERR_PARSE, AL.data);
    BAD_EDIT("truncated inside the table", b.n = AL.table + 10, PSIMP_ERR_PARSE, AL.table);
    BAD_EDIT("table offset 0", laz_set64(b.p + AL.data, 0), PSIMP_ERR_PARSE, AL.data);
    BAD_EDIT("table offset past the end", laz_set64(b.p + AL.data, autzen.n + 3), PSIMP_ERR_PARSE, AL.data);
    BAD_EDIT("table offset -1 without a trailer", laz_set64(b.p + AL.data, ~(uint64_t)0), PSIMP_ERR_PARSE, 1);
    BAD_EDIT("table version 1", b.p[AL.table] = 1, PSIMP_ERR_UNSUPPORTED, AL.table);
    BAD_EDIT("too few chunks", laz_set32(b.p + AL.table + 4, 2), PSIMP_ERR_PARSE, AL.table);
    BAD_EDIT("absurd chunk count", laz_set32(b.p + AL.table + 4, 4000000000u), PSIMP_ERR_PARSE, AL.table);
    BAD_EDIT("absurd point count", laz_set32(b.p + 107, 4000000000u), PSIMP_ERR_PARSE, AL.table);
    BAD_EDIT("chunk bytes corrupt", b.p[AL.first + (size_t)AL.sizes[0] + 5000] ^= 0x5A, PSIMP_ERR_PARSE, AL.first + (size_t)AL.sizes[0]);
    BAD_EDIT("first chunk corrupt", b.p[AL.first + 100] ^= 0xFF, PSIMP_ERR_PARSE, AL.first);
    BAD_EDIT("unknown item type", b.p[vi] = 99, PSIMP_ERR_UNSUPPORTED, vi);
    BAD_EDIT("point14 item", b.p[vi] = 10, PSIMP_ERR_UNSUPPORTED, vi);
    BAD_EDIT("item version 1", b.p[vi + 4] = 1, PSIMP_ERR_UNSUPPORTED, vi);
    BAD_EDIT("item version 9", b.p[vi + 6 + 4] = 9, PSIMP_ERR_UNSUPPORTED, vi);
    BAD_EDIT("item size", b.p[vi + 2] = 21, PSIMP_ERR_PARSE, vi);
    BAD_EDIT("item twice", memcpy(b.p + vi + 12, b.p + vi + 6, 6), PSIMP_ERR_UNSUPPORTED, vi);
    BAD_EDIT("items do not make the record", b.p[105] = 35, PSIMP_ERR_PARSE, 105);
    BAD_EDIT("no items", b.p[AL.vlr + 32] = 0, PSIMP_ERR_PARSE, AL.vlr);
    BAD_EDIT("many items", b.p[AL.vlr + 32] = 200, PSIMP_ERR_PARSE, AL.vlr);
    BAD_EDIT("coder 1", b.p[AL.vlr + 2] = 1, PSIMP_ERR_UNSUPPORTED, AL.vlr);
    BAD_EDIT("compressor 1 (pointwise)", b.p[AL.vlr] = 1, PSIMP_ERR_UNSUPPORTED, AL.vlr);
    BAD_EDIT("chunk size 0", laz_set32(b.p + AL.vlr + 12, 0), PSIMP_ERR_PARSE, AL.vlr);
    BAD_EDIT("no laszip VLR", b.p[AL.vlr - 54 + 2] = 'X', PSIMP_ERR_PARSE, 1);
    BAD_EDIT("point format 6", b.p[104] = 0x86, PSIMP_ERR_UNSUPPORTED, 1);
    BAD_EDIT("point format 6 (bit 6)", b.p[104] = 0x46, PSIMP_ERR_UNSUPPORTED, 1);
    /* the chunk table lies */
    memcpy(sz, AL.sizes, sizeof(sz));
    sz[0] += 10; sz[1] -= 10;
    b = with_table(sz, 3, AUTZEN_POINTS); bad_case("chunk 0 said longer", &b, PSIMP_ERR_PARSE, AL.first); sb_free(&b);
    memcpy(sz, AL.sizes, sizeof(sz));
    sz[0] -= 10; sz[1] += 10;
    b = with_table(sz, 3, AUTZEN_POINTS); bad_case("chunk 0 said shorter", &b, PSIMP_ERR_PARSE, AL.first); sb_free(&b);
    memcpy(sz, AL.sizes, sizeof(sz));
    sz[2] += 1000;
    b = with_table(sz, 3, AUTZEN_POINTS); bad_case("chunk 2 past the table", &b, PSIMP_ERR_PARSE, AL.first); sb_free(&b);
    sz[2] = 20;
    b = with_table(sz, 3, AUTZEN_POINTS); bad_case("chunk shorter than a record", &b, PSIMP_ERR_PARSE, AL.first); sb_free(&b);
    { /* a variable chunk claiming a billion points in its bytes: refused before any allocation for them */
        size_t u = laz_prefix_bytes(autzen.p, autzen.n, 40);
        uint64_t s1[1], c1[1] = {1000000000u};
        sb o = {0, 0, 0};
        s1[0] = u;
        laz_rebuild(&o, autzen.p, &AL, 1000000000u, 0xFFFFFFFFu, autzen.p + AL.first, u, 1, s1, c1, 0);
        io_max_alloc = 0;
        bad_case("a billion points in one chunk", &o, PSIMP_ERR_PARSE, AL.first);
        CHECKM(io_max_alloc < (1u << 20), "largest allocation %zu bytes", io_max_alloc);
        sb_free(&o);
    }
#undef BAD_EDIT
}

/* Bad LAS 1.4 layered input, made from a test-writer file (format 10, extra bytes, chunks of 37):
 * lying layer sizes and point counts, truncated layers, corrupt layer bytes, absurd counts; each
 * a clear error with a byte offset inside the file, no output, small allocations only. */
static void test_laz14_bad_input(void)
{
    size_t n = 200, reclen = 30 + 8 + 29 + 3, c0, sz0, q, k;
    unsigned char *recs = laz14_random_records(10, 3, n, 99, 0);
    sb f = {0, 0, 0}, b;
    laz_layout L;
    CHECK(recs && laz_write14(&f, 10, 3, recs, n, 37u, 0, 3) && laz_parse(f.p, f.n, &L) && L.nch == 6);
    c0 = L.first; sz0 = (size_t)L.sizes[0];
    q = c0 + reclen; /* the chunk's point count, then its 15 layer sizes */
#define BAD14(name, edit, want, off) do { b.p = (unsigned char *)malloc(f.n); b.n = b.cap = f.n; memcpy(b.p, f.p, f.n); edit; \
                                          bad_case(name, &b, want, off); sb_free(&b); } while (0)
    BAD14("1.4: chunk count lies", laz_set32(b.p + q, 36), PSIMP_ERR_PARSE, c0);
    BAD14("1.4: chunk count huge", laz_set32(b.p + q, 0xFFFFFFFFu), PSIMP_ERR_PARSE, c0);
    BAD14("1.4: a layer one byte longer", laz_set32(b.p + q + 4 + 4, laz_le32(b.p + q + 4 + 4) + 1), PSIMP_ERR_PARSE, c0);
    BAD14("1.4: a layer size huge", laz_set32(b.p + q + 4 + 8, 0xFFFFFFF0u), PSIMP_ERR_PARSE, c0);
    BAD14("1.4: byte moved between layers", (laz_set32(b.p + q + 4, laz_le32(b.p + q + 4) - 1),
                                             laz_set32(b.p + q + 8, laz_le32(b.p + q + 8) + 1)), PSIMP_ERR_PARSE, c0);
    BAD14("1.4: empty xy layer", (laz_set32(b.p + q + 8, laz_le32(b.p + q + 8) + laz_le32(b.p + q + 4)), laz_set32(b.p + q + 4, 0)),
          PSIMP_ERR_PARSE, c0);
    BAD14("1.4: xy layer 2 bytes", (laz_set32(b.p + q + 8, laz_le32(b.p + q + 8) + laz_le32(b.p + q + 4) - 2),
                                    laz_set32(b.p + q + 4, 2)), PSIMP_ERR_PARSE, c0);
    BAD14("1.4: layers zeroed", memset(b.p + q + 4 + 60, 0, sz0 - reclen - 4 - 60), PSIMP_ERR_PARSE, c0);
    BAD14("1.4: layers 0xFF", memset(b.p + q + 4 + 60, 0xFF, sz0 - reclen - 4 - 60), PSIMP_ERR_PARSE, c0);
    BAD14("1.4: truncated inside chunk 1", b.n = c0 + sz0 + 300, PSIMP_ERR_PARSE, L.data);
    BAD14("1.4: no room for the layer sizes", (b.n = c0 + reclen + 20, laz_set64(b.p + L.data, 0)), PSIMP_ERR_PARSE, L.data);
    BAD14("1.4: item version 5", b.p[L.vlr + 34 + 4] = 5, PSIMP_ERR_UNSUPPORTED, L.vlr);
    BAD14("1.4: compressor 2", b.p[L.vlr] = 2, PSIMP_ERR_UNSUPPORTED, L.vlr);
    BAD14("1.4: point10 item", b.p[L.vlr + 34] = 6, PSIMP_ERR_UNSUPPORTED, L.vlr);
    BAD14("1.4: rgb14 and rgbnir14", b.p[L.vlr + 34 + 18] = 11, PSIMP_ERR_PARSE, L.vlr);
    for (k = 0; k < 15; ++k) { /* every layer of chunk 0 with a flipped byte in its middle: an error or other values, never a crash */
        size_t at = q + 4 + 60, j;
        psimp_pointcloud c;
        psimp_diag d;
        for (j = 0; j < k; ++j) at += laz_le32(f.p + q + 4 + 4 * j);
        if (!laz_le32(f.p + q + 4 + 4 * k)) continue;
        b.p = (unsigned char *)malloc(f.n); b.n = b.cap = f.n; memcpy(b.p, f.p, f.n);
        b.p[at + laz_le32(f.p + q + 4 + 4 * k) / 2] ^= 0x5A;
        if (psimp_pointcloud_read_memory(b.p, b.n, PSIMP_FORMAT_AUTO, NULL, &c, &d) == PSIMP_OK) psimp_pointcloud_free(&c);
        else CHECKM(d.byte_offset >= c0 && d.byte_offset <= f.n && d.message[0], "layer %zu flipped: %s (byte %zu)", k, d.message, d.byte_offset);
        sb_free(&b);
    }
    { /* the 64-bit count says 2^40 points: refused from the chunk table, small allocations only */
        b.p = (unsigned char *)malloc(f.n); b.n = b.cap = f.n; memcpy(b.p, f.p, f.n);
        laz_set64(b.p + 247, (uint64_t)1 << 40);
        io_max_alloc = 0;
        bad_case("1.4: 2^40 points", &b, PSIMP_ERR_PARSE, L.data);
        CHECKM(io_max_alloc < (1u << 20), "largest allocation %zu bytes", io_max_alloc);
        sb_free(&b);
    }
#undef BAD14
    sb_free(&f);
    free(recs);
}

/* The test writer's files (every point format 0-5, extra bytes, fixed and variable chunks of many
 * sizes) read back to the records written. A round trip: it proves the items' decoders against
 * their mirror, the chunking and the extra-byte and wave-packet paths, not conformance. */
typedef struct rec_cmp { const unsigned char *want; size_t reclen, n, bad; } rec_cmp;
static psimp_result cmp_visit(void *user, const unsigned char *rec)
{
    rec_cmp *c = (rec_cmp *)user;
    if (memcmp(rec, c->want + c->n * c->reclen, c->reclen) != 0) c->bad++;
    c->n++;
    return PSIMP_OK;
}
static void test_laz_round_trip(void)
{
    int fmt, e, ch;
    for (fmt = 0; fmt <= 5; ++fmt)
        for (e = 0; e < 2; ++e)
            for (ch = 0; ch < 3; ++ch) {
                static const unsigned extras[2] = {0, 5};
                size_t n = 700 + 13 * (size_t)fmt;
                unsigned reclen = laz_item_sizes[fmt] + extras[e];
                unsigned char *recs = laz_random_records(fmt, extras[e], n, (uint64_t)(fmt * 10 + e * 3 + ch + 1));
                sb o = {0, 0, 0};
                psimp__io_src s;
                psimp__io_las_info li;
                psimp__laz z;
                psimp_diag d;
                psimp_pointcloud c;
                rec_cmp rc;
                psimp_result r;
                CHECK(recs && laz_write(&o, fmt, extras[e], recs, n, ch == 0 ? 50000u : ch == 1 ? 37u : 0xFFFFFFFFu, 60));
                memset(&li, 0, sizeof(li));
                memset(&z, 0, sizeof(z));
                rc.want = recs; rc.reclen = reclen; rc.n = rc.bad = 0;
                psimp__io_src_memory(&s, o.p, o.n, NULL);
                r = psimp__io_las_header(&s, &li, &d);
                if (!r) r = psimp__io_laz_open(&s, &li, &z, &d);
                if (!r) r = psimp__laz_read(&s, &li, &z, cmp_visit, &rc, &d);
                psimp__laz_free(&z);
                CHECKM(r == PSIMP_OK && rc.n == n && rc.bad == 0, "format %d, %u extra bytes, chunking %d: %s, %zu records, %zu differ",
                       fmt, extras[e], ch, r ? d.message : "ok", rc.n, rc.bad);
                CHECK(psimp_pointcloud_read_memory(o.p, o.n, PSIMP_FORMAT_AUTO, NULL, &c, &d) == PSIMP_OK && c.count == n);
                if (c.count == n) CHECK(c.returns[n - 1] == ((recs[(n - 1) * reclen + 14] & 7u) | ((recs[(n - 1) * reclen + 14] & 0x38u) << 1)));
                psimp_pointcloud_free(&c);
                sb_free(&o);
                free(recs);
            }
}

/* Every allocation failing in turn: PSIMP_ERR_OUT_OF_MEMORY, nothing leaked. */
/* Decodes a LAZ buffer record by record against `want` (n records of reclen bytes). */
static psimp_result decode_cmp(const sb *o, const unsigned char *want, size_t reclen, rec_cmp *rc, psimp_diag *d)
{
    psimp__io_src s;
    psimp__io_las_info li;
    psimp__laz z;
    psimp_result r;
    memset(&li, 0, sizeof(li));
    memset(&z, 0, sizeof(z));
    rc->want = want; rc->reclen = reclen; rc->n = rc->bad = 0;
    psimp__io_src_memory(&s, o->p, o->n, NULL);
    r = psimp__io_las_header(&s, &li, d);
    if (!r) r = psimp__io_laz_open(&s, &li, &z, d);
    if (!r) r = psimp__laz_read(&s, &li, &z, cmp_visit, rc, d);
    psimp__laz_free(&z);
    return r;
}

/* A COPC-shaped copy of a LAS 1.4 LAZ buffer f (variable chunks): a "copc" info VLR before the
 * laszip one and a hierarchy EVLR after the chunk table, as COPC files have them. */
static sb copc_shape(const sb *f)
{
    sb o = {0, 0, 0};
    laz_layout L;
    size_t vstart, add = 54 + 160;
    unsigned char v[54 + 160], e[60 + 32];
    if (!laz_parse(f->p, f->n, &L)) return o;
    vstart = L.vlr - 54;
    memset(v, 0, sizeof(v));
    memcpy(v + 2, "copc", 4);
    v[18] = 1; v[20] = 160;
    memset(e, 0, sizeof(e));
    memcpy(e + 2, "copc", 4);
    e[18] = 0xE8; e[19] = 0x03; /* record 1000: the hierarchy */
    e[20] = 32;
    sb_put(&o, f->p, vstart);
    sb_put(&o, v, sizeof(v));
    sb_put(&o, f->p + vstart, f->n - vstart);
    laz_set32(o.p + 96, laz_le32(o.p + 96) + (uint32_t)add);
    laz_set32(o.p + 100, 2);
    laz_set64(o.p + L.data + add, L.table + add);
    laz_set64(o.p + 235, o.n); /* the EVLR starts at the end */
    laz_set32(o.p + 243, 1);
    sb_put(&o, e, sizeof(e));
    return o;
}

/* LAS 1.4 layered files from the test writer (point formats 6-10, extra bytes, item versions 3
 * and 4, fixed and variable chunks, four scanner channels, fields held still so that their layers
 * are empty; with variable chunks also COPC-shaped, with the COPC VLR and EVLR) read back to the
 * records written: the layered decoder against its mirror, not against LASzip (no LAS 1.4 LAZ
 * file from LASzip is at hand). */
static void test_laz14_round_trip(void)
{
    static const unsigned stills[4] = {0, 1 | 4 | 16 | 64 | 256 | 1024, 2 | 8 | 32 | 128 | 512 | 2048, 0xFFF};
    int fmt, e, ch, v;
    for (fmt = 6; fmt <= 10; ++fmt)
        for (e = 0; e < 2; ++e)
            for (ch = 0; ch < 3; ++ch)
                for (v = 0; v < 4; ++v) {
                    static const unsigned extras[2] = {0, 3};
                    size_t n = 600 + 17 * (size_t)fmt, reclen = 30 + laz14_rgb_sizes[fmt] + 29 * (fmt >= 9) + extras[e];
                    unsigned char *recs = laz14_random_records(fmt, extras[e], n, (uint64_t)(fmt * 31 + e * 7 + ch * 3 + v + 1), stills[v]);
                    sb o = {0, 0, 0};
                    psimp_diag d;
                    psimp_pointcloud c;
                    rec_cmp rc;
                    psimp_result r;
                    CHECK(recs && laz_write14(&o, fmt, extras[e], recs, n, ch == 0 ? 50000u : ch == 1 ? 37u : 0xFFFFFFFFu, 40, 3 + (unsigned)(v & 1)));
                    r = decode_cmp(&o, recs, reclen, &rc, &d);
                    CHECKM(r == PSIMP_OK && rc.n == n && rc.bad == 0, "format %d, %u extra bytes, chunking %d, still %x: %s, %zu records, %zu differ",
                           fmt, extras[e], ch, stills[v], r ? d.message : "ok", rc.n, rc.bad);
                    CHECK(psimp_pointcloud_read_memory(o.p, o.n, PSIMP_FORMAT_AUTO, NULL, &c, &d) == PSIMP_OK && c.count == n);
                    if (c.count == n) CHECK(c.returns[n - 1] == recs[(n - 1) * reclen + 14] && c.classification[n - 1] == recs[(n - 1) * reclen + 16]);
                    psimp_pointcloud_free(&c);
                    if (ch == 2) { /* COPC-shaped: every point, in file order */
                        sb cp = copc_shape(&o);
                        r = decode_cmp(&cp, recs, reclen, &rc, &d);
                        CHECKM(cp.n && r == PSIMP_OK && rc.n == n && rc.bad == 0, "COPC-shaped format %d: %s", fmt, r ? d.message : "ok");
                        sb_free(&cp);
                    }
                    sb_free(&o);
                    free(recs);
                }
}

static void test_laz_fault_injection(void)
{
    size_t u = laz_prefix_bytes(autzen.p, autzen.n, 40);
    uint64_t sz[2], ct[2] = {40, 40};
    sb two = {0, 0, 0}, o = {0, 0, 0};
    psimp_pointcloud c;
    psimp_result r;
    sz[0] = sz[1] = u;
    sb_put(&two, autzen.p + AL.first, u);
    sb_put(&two, autzen.p + AL.first, u);
    laz_rebuild(&o, autzen.p, &AL, 80, 0xFFFFFFFFu, two.p, two.n, 2, sz, ct, 0);
    FAULT_INJECT(r, { r = psimp_pointcloud_read_memory(o.p, o.n, PSIMP_FORMAT_AUTO, NULL, &c, NULL);
                      if (r == PSIMP_OK) { CHECK(c.count == 80 && c.returns); }
                      psimp_pointcloud_free(&c); });
    sb_free(&two);
    sb_free(&o);
    { /* a LAS 1.4 file: four scanner channels, colour, near infrared, wave packets, extra bytes */
        unsigned char *recs = laz14_random_records(10, 3, 120, 5, 0);
        CHECK(recs && laz_write14(&o, 10, 3, recs, 120, 37u, 0, 4));
        FAULT_INJECT(r, { r = psimp_pointcloud_read_memory(o.p, o.n, PSIMP_FORMAT_AUTO, NULL, &c, NULL);
                          if (r == PSIMP_OK) { CHECK(c.count == 120 && c.returns); }
                          psimp_pointcloud_free(&c); });
        sb_free(&o);
        free(recs);
    }
}

/* The coder's renormalisation trusts its state (no test on its fast path): after every step
 * length is at least 2^24 and value below it, and a symbol is below its model's size (the
 * tables' index), whatever the bytes. Random, constant and sparse byte patterns through every kind of step (bit model,
 * models of 2 to 516 symbols, raw bits), until and past the end of the bytes. */
static void test_laz_coder_state(void)
{
    static const uint32_t sizes[7] = {2, 3, 6, 17, 33, 256, 516};
    enum { NB = 1 << 16 };
    unsigned char *b = (unsigned char *)malloc(NB);
    psimp__laz_model m[7];
    psimp__laz_bit bit;
    int pat, i, ok = 1;
    uint64_t st = 88172645463325252ull;
    CHECK(b != NULL);
    if (!b) return;
    memset(m, 0, sizeof(m));
    for (i = 0; i < 7; ++i) CHECK(psimp__laz_model_alloc(NULL, &m[i], sizes[i]) == PSIMP_OK);
    for (pat = 0; pat < 5 && ok; ++pat) {
        psimp__laz_ac a;
        size_t j, steps = 0;
        for (j = 0; j < NB; ++j) {
            st ^= st << 13; st ^= st >> 7; st ^= st << 17;
            b[j] = (unsigned char)(pat == 0 ? st >> 56 : pat == 1 ? 0x00 : pat == 2 ? 0xFF : pat == 3 ? (j & 1 ? 0xFF : 0x00)
                                                                     : ((st >> 56) < 8 ? st >> 48 : 0));
        }
        for (i = 0; i < 7; ++i) psimp__laz_model_init(&m[i]);
        psimp__laz_bit_init(&bit);
        psimp__laz_ac_init(&a, b, b + NB);
        while (a.p < a.end || steps < 400000) { /* on past the end: the slow path keeps the state too */
            unsigned k, v;
            st ^= st << 13; st ^= st >> 7; st ^= st << 17;
            k = (unsigned)(st >> 60) % 10u;
            if (k < 7) { v = psimp__laz_sym(&a, &m[k]); ok &= v < sizes[k]; }
            else if (k == 7) { v = psimp__laz_bit_dec(&a, &bit); ok &= v < 2; }
            else (void)psimp__laz_raw(&a, k == 8 ? 1 + (unsigned)(st >> 40) % 19u : 32); /* (on bad bytes a value may pass its bits: no index) */
            ok &= a.length >= PSIMP__LAZ_MINLEN && a.value < a.length;
            if (!ok || ++steps > 2000000) break;
        }
        CHECKM(ok, "pattern %d, step %lu: value %lu, length %lu", pat, (unsigned long)steps, (unsigned long)a.value, (unsigned long)a.length);
    }
    for (i = 0; i < 7; ++i) psimp__laz_model_free(NULL, &m[i]);
    free(b);
}

/* The decode table against the distribution itself: models of every table shape (2 symbols,
 * fewer slices than symbols, slices that meet many symbols) skewed by updates as a decode makes
 * them; at checkpoints every quotient a step can meet (up to 2^15 + 2^6) must give the symbol
 * whose interval holds the value, through the table (likely-symbol guess off) and with the guess. */
static void test_laz_decode_table(void)
{
    static const uint32_t sizes[8] = {2, 3, 6, 17, 33, 256, 516, 2048};
    static const uint32_t ls[2] = {512, 131071}; /* the smallest and largest length >> 15 */
    unsigned char bytes[64];
    uint64_t st = 0x9E3779B97F4A7C15ull;
    int i, ok = 1, checked = 0;
    memset(bytes, 0x5A, sizeof(bytes));
    for (i = 0; i < 8 && ok; ++i) {
        psimp__laz_model m;
        uint32_t n = sizes[i], step, skew = 1 + (uint32_t)i % 3u;
        memset(&m, 0, sizeof(m));
        CHECK(psimp__laz_model_alloc(NULL, &m, n) == PSIMP_OK);
        if (!m.dc) return;
        psimp__laz_model_init(&m);
        for (step = 0; step < 60000 && ok; ++step) {
            uint32_t sym;
            st ^= st << 13; st ^= st >> 7; st ^= st << 17;
            /* mostly small symbols (a peaked distribution), sometimes any */
            sym = (st >> 61) ? (uint32_t)((st >> 8) % (1u + (n >> skew))) : (uint32_t)((st >> 20) % n);
            ++m.dc[2 * sym + 1];
            if (--m.until == 0) psimp__laz_model_update(&m);
            if (step % 15000 == 14999) {
                int li, guess;
                for (li = 0; li < 2; ++li)
                    for (guess = 0; guess < 2; ++guess) {
                        uint32_t L = ls[li], length = (uint32_t)(((uint64_t)L + 1) << 15) - 1u, dv, fast = m.fast, until = m.until;
                        for (dv = 0; dv <= (length - 1u) / L && ok; ++dv) {
                            uint64_t v = (uint64_t)dv * L + (dv * 7919u) % L;
                            psimp__laz_ac a;
                            uint32_t got, lo, hi;
                            if (v >= length) continue;
                            psimp__laz_ac_init(&a, bytes, bytes + sizeof(bytes));
                            a.value = (uint32_t)v; a.length = length;
                            m.fast = guess ? fast : 0;
                            m.until = 0xFFFFFFFFu; /* no update inside the sweep: the table stays the one checked */
                            got = psimp__laz_sym(&a, &m);
                            lo = m.dc[2 * got] * L;
                            hi = got + 1 < n ? m.dc[2 * got + 2] * L : length;
                            ok &= got < n && lo <= v && v < hi;
                            if (got < n) --m.dc[2 * got + 1];
                            ++checked;
                            CHECKM(ok, "model of %lu symbols, length >> 15 = %lu, quotient %lu: symbol %lu", (unsigned long)n,
                                   (unsigned long)L, (unsigned long)dv, (unsigned long)got);
                        }
                        m.fast = fast; m.until = until;
                    }
            }
        }
        psimp__laz_model_free(NULL, &m);
    }
    CHECK(checked > 1000000);
}

int main(void)
{
    if (!load_fixture()) {
        fprintf(stderr, "test_laz: cannot read tests/data/autzen_trim.laz (run from the repository root)\n");
        printf("0 passed, 1 failed\n");
        return 1;
    }
    RUN(test_laz_conformance);
    RUN(test_laz_load);
    RUN(test_laz_variants);
    RUN(test_laz_bad_input);
    RUN(test_laz_round_trip);
    RUN(test_laz14_round_trip);
    RUN(test_laz14_bad_input);
    RUN(test_laz_fault_injection);
    RUN(test_laz_coder_state);
    RUN(test_laz_decode_table);
    sb_free(&autzen);
    return TEST_END();
}
