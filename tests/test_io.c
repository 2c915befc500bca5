/* tests/test_io.c - readers and writers (>>io): segment text, PLY, OBJ, XYZ, LAS.
 * Every file is generated here (under build/test_io_tmp*), nothing is read from ../shared. */
#include "test.h"
/* Wrap the counting allocator to record the largest single request: the "no allocation larger
 * than the file can justify" checks read it. */
static size_t io_max_alloc;
static void *io_malloc(void *ctx, size_t n) { if (n > io_max_alloc) io_max_alloc = n; return test_malloc(ctx, n); }
static void *io_realloc(void *ctx, void *p, size_t o, size_t n) { if (n > io_max_alloc) io_max_alloc = n; return test_realloc(ctx, p, o, n); }
#undef POLYSIMP_MALLOC
#undef POLYSIMP_REALLOC
#define POLYSIMP_MALLOC(ctx, size) io_malloc((ctx), (size))
#define POLYSIMP_REALLOC(ctx, ptr, old_size, new_size) io_realloc((ctx), (ptr), (old_size), (new_size))
/* small read chunks, so that the file readers refill (and grow for long lines) many times */
#define PSIMP__IO_CHUNK ((size_t)1000)
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdint.h>
#include "fuzz/io_samples.h"

/* Scratch files go to build/ when run from the repository root, else to /tmp. */
static const char *tmp_dir = "build";
static char tmp_path_buf[256];
static const char *tmp_path(const char *name)
{
    snprintf(tmp_path_buf, sizeof(tmp_path_buf), "%s/test_io_%s", tmp_dir, name);
    return tmp_path_buf;
}
static void pick_tmp_dir(void)
{
    FILE *f = fopen(tmp_path("probe"), "wb");
    if (f) { fclose(f); remove(tmp_path("probe")); } else tmp_dir = "/tmp";
}
PSIMP__MAYBE_UNUSED static int write_file(const char *path, const void *data, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    if (n && fwrite(data, 1, n, f) != n) { fclose(f); return 0; }
    return fclose(f) == 0;
}
static psimp_result seg_parse(const char *text, psimp_segment2 **segs, size_t *n, psimp_diag *d)
{
    return psimp_segments_parse_text(text, strlen(text), NULL, segs, n, d);
}

/* ======================= segment text ======================= */
static void test_segments_basic(void)
{
    const char *text = "# header comment\n\n1 2 3 4\n  -1.5e3\t2.25 0 0.125   # trailing\r\n"
                       "   \n#x\n5 6 7 8#c";
    psimp_segment2 *s = NULL;
    size_t n = 0;
    psimp_diag d;
    CHECK(seg_parse(text, &s, &n, &d) == PSIMP_OK);
    CHECK(n == 3);
    if (n == 3) {
        CHECK(s[0].x0 == 1 && s[0].y0 == 2 && s[0].x1 == 3 && s[0].y1 == 4);
        CHECK(s[1].x0 == -1500 && s[1].y0 == 2.25 && s[1].x1 == 0 && s[1].y1 == 0.125);
        CHECK(s[2].x0 == 5 && s[2].y1 == 8);
    }
    psimp_segments_free_array(NULL, s, n);
    CHECK(seg_parse("", &s, &n, &d) == PSIMP_OK && n == 0 && s == NULL);
    CHECK(psimp_segments_parse_text(NULL, 0, NULL, &s, &n, &d) == PSIMP_OK && n == 0);
    CHECK(seg_parse("\n\n# only comments\n", &s, &n, NULL) == PSIMP_OK && n == 0);
    /* not NUL-terminated: the parser must stop at length */
    CHECK(psimp_segments_parse_text("1 2 3 4\n9 9 9 99999", 8, NULL, &s, &n, &d) == PSIMP_OK && n == 1);
    psimp_segments_free_array(NULL, s, n);
}

static void test_segments_errors(void)
{
    struct { const char *text; psimp_result r; size_t line; } c[] = {
        {"1 2 3\n", PSIMP_ERR_PARSE, 1},
        {"1 2 3 4\n1 2 3 4 5\n", PSIMP_ERR_PARSE, 2},
        {"1 2 3 4\n\n1 2 x 4\n", PSIMP_ERR_PARSE, 3},
        {"1 2 3 nan\n", PSIMP_ERR_NONFINITE, 1},
        {"# c\n1 2 inf 4\n", PSIMP_ERR_NONFINITE, 2},
        {"1 2 3 -Infinity\n", PSIMP_ERR_NONFINITE, 1},
        {"1 2 3 1e999\n", PSIMP_ERR_NONFINITE, 1},
        {"1 2 3 0x10\n", PSIMP_ERR_PARSE, 1},
        {"1 2 3 4,\n", PSIMP_ERR_PARSE, 1},
        {"1 2 3 1e\n", PSIMP_ERR_PARSE, 1},
        {"1 2 3 .\n", PSIMP_ERR_PARSE, 1},
        {"1 2 3 4\n5\n", PSIMP_ERR_PARSE, 2},
    };
    size_t i;
    for (i = 0; i < sizeof(c) / sizeof(c[0]); ++i) {
        psimp_segment2 *s = (psimp_segment2 *)1;
        size_t n = 7;
        psimp_diag d;
        psimp_result r = seg_parse(c[i].text, &s, &n, &d);
        CHECKM(r == c[i].r, "case %d gave %d", (int)i, (int)r);
        CHECKM(d.line == c[i].line, "case %d line %d", (int)i, (int)d.line);
        CHECK(s == NULL && n == 0);
        CHECK(strstr(d.message, "line") != NULL);
    }
}

static void test_segments_byte_offsets(void)
{
    psimp_segment2 *s;
    size_t n;
    psimp_diag d;
    CHECK(seg_parse("1 2 3 4\n5 6 x 8\n", &s, &n, &d) == PSIMP_ERR_PARSE && d.line == 2 && d.byte_offset == 12);
    CHECK(strstr(d.message, "'x'") != NULL || strstr(d.message, "x is not") != NULL);
    CHECK(seg_parse("1 2 3 4\n\n  1 2\n", &s, &n, &d) == PSIMP_ERR_PARSE && d.line == 3 && d.byte_offset == 9);
    CHECK(seg_parse("1 2 3 4 # ok\n1 2 3 nan\n", &s, &n, &d) == PSIMP_ERR_NONFINITE && d.byte_offset == 19);
}

static void test_segments_long_lines_and_exact(void)
{
    /* a line of 1 MB of spaces then the numbers, and values that need all 17 digits */
    size_t pad = 1u << 20, i;
    psimp_segment2 in[3], *s = NULL;
    size_t n = 0;
    char *text = (char *)malloc(pad + 512);
    psimp_diag d;
    memset(text, ' ', pad);
    snprintf(text + pad, 512, "0.1 0.2 0.30000000000000004 1e-300\n");
    CHECK(seg_parse(text, &s, &n, &d) == PSIMP_OK && n == 1);
    if (n == 1) CHECK(s[0].x0 == 0.1 && s[0].y0 == 0.2 && s[0].x1 == 0.1 + 0.2 && s[0].y1 == 1e-300);
    psimp_segments_free_array(NULL, s, n);
    free(text);
    test_seed(7);
    in[0].x0 = 654321.123456789; in[0].y0 = 5432109.87654321; in[0].x1 = -0.0; in[0].y1 = 5e-324;
    in[1].x0 = 1.7976931348623157e308; in[1].y0 = -2.2250738585072014e-308; in[1].x1 = 1.0 / 3.0; in[1].y1 = 2.0 / 3.0;
    in[2].x0 = test_range(-1e6, 1e6); in[2].y0 = test_range(-1e6, 1e6); in[2].x1 = test_uniform(); in[2].y1 = 123456789012345678.0;
    CHECK(psimp_segments_save_text(tmp_path("segs.txt"), in, 3, &d) == PSIMP_OK);
    CHECK(psimp_segments_load_text(tmp_path("segs.txt"), NULL, &s, &n, &d) == PSIMP_OK && n == 3);
    for (i = 0; i < n && i < 3; ++i) CHECK(memcmp(&s[i], &in[i], sizeof(in[i])) == 0);
    psimp_segments_free_array(NULL, s, n);
    in[1].y1 = NAN;
    CHECK(psimp_segments_save_text(tmp_path("segs_bad.txt"), in, 3, &d) == PSIMP_ERR_NONFINITE && d.byte_offset == 1);
    CHECK(psimp_segments_load_text(tmp_path("does_not_exist.txt"), NULL, &s, &n, &d) == PSIMP_ERR_IO);
    /* a file longer than the 1 MiB chunk with lines crossing chunk borders */
    {
        FILE *f = fopen(tmp_path("segs_big.txt"), "wb");
        size_t k, ok = 1;
        for (k = 0; k < 60000; ++k) fprintf(f, "%u.5 %u 1e-3 -%u   # comment number %u\n",
                                            (unsigned)k, (unsigned)(2 * k), (unsigned)k, (unsigned)k);
        fclose(f);
        CHECK(psimp_segments_load_text(tmp_path("segs_big.txt"), NULL, &s, &n, &d) == PSIMP_OK && n == 60000);
        for (k = 0; k < n; ++k)
            ok &= s[k].x0 == (double)k + 0.5 && s[k].y0 == (double)(2 * k) && s[k].x1 == 1e-3 && s[k].y1 == -(double)k;
        CHECK(ok);
        psimp_segments_free_array(NULL, s, n);
        remove(tmp_path("segs_big.txt"));
    }
}

static void test_segments_fault(void)
{
    const char *text = "1 2 3 4\n5 6 7 8\n9 10 11 12\n1 2 3 4\n5 6 7 8\n9 10 11 12\n"
                       "1 2 3 4\n5 6 7 8\n9 10 11 12\n1 2 3 4\n5 6 7 8\n9 10 11 12\n"
                       "1 2 3 4\n5 6 7 8\n9 10 11 12\n1 2 3 4\n5 6 7 8\n9 10 11 12\n";
    psimp_result r;
    psimp_segment2 *s;
    size_t n;
    FAULT_INJECT(r, { r = seg_parse(text, &s, &n, NULL); if (r == PSIMP_OK) { CHECK(n == 18); psimp_segments_free_array(NULL, s, n); } });
}

/* ======================= PLY ======================= */
static const double type_vals[8][3] = {
    {-128, 0, 127}, {0, 200, 255}, {-32768, 12345, 32767}, {0, 40000, 65535},
    {-2147483648.0, 7, 2147483647.0}, {0, 3000000000.0, 4294967295.0},
    {-1.5, 0.100000001490116119384765625, 3.4028234663852886e38}, {654321.123456789, -1e-300, 4.9406564584124654e-324}};
static const double label_vals[3] = {-5, 0, 2147483647.0};

/* Reads from an exact-size copy, so that AddressSanitizer sees any read past the end. */
static psimp_result read_cloud(const sb *b, psimp_file_format f, const char *label, psimp_pointcloud *c, psimp_diag *d)
{
    psimp_read_options o = psimp_read_options_default();
    unsigned char *copy = (unsigned char *)malloc(b->n ? b->n : 1);
    psimp_result r;
    o.label_property = label;
    memcpy(copy, b->p, b->n);
    r = psimp_pointcloud_read_memory(copy, b->n, f, &o, c, d);
    free(copy);
    return r;
}
static psimp_result read_mesh(const sb *b, psimp_file_format f, psimp_mesh *m, psimp_diag *d)
{
    unsigned char *copy = (unsigned char *)malloc(b->n ? b->n : 1);
    psimp_result r;
    memcpy(copy, b->p, b->n);
    r = psimp_mesh_read_memory(copy, b->n, f, NULL, m, d);
    free(copy);
    return r;
}

static void test_ply_every_type_and_encoding(void)
{
    int enc, t, alias;
    for (enc = 0; enc < 3; ++enc)
        for (t = 0; t < 8; ++t)
            for (alias = 0; alias < 2; ++alias) {
                sb b = {0, 0, 0};
                const char *tn = alias ? sample_type_alias[t] : sample_type_name[t];
                int i, lt = t < 6 ? (t == 5 ? 4 : t) : 4; /* label of an integer type that holds label_vals */
                psimp_pointcloud c;
                psimp_diag d;
                psimp_result r;
                if (t < 4) lt = t; /* small types: labels within their range */
                sb_printf(&b, "ply\nformat %s 1.0\ncomment type %s\nelement vertex 3\nproperty %s x\nproperty %s y\n"
                              "property %s z\nproperty %s label\nend_header\n",
                          sample_enc_name[enc], tn, tn, tn, tn, alias ? sample_type_alias[lt] : sample_type_name[lt]);
                for (i = 0; i < 3; ++i) {
                    double lv = lt < 4 ? type_vals[lt][i] : label_vals[i];
                    sb_ply_value(&b, t, type_vals[t][i], enc);
                    sb_ply_value(&b, t, type_vals[t][(i + 1) % 3], enc);
                    sb_ply_value(&b, t, type_vals[t][(i + 2) % 3], enc);
                    sb_ply_value(&b, lt, lv, enc);
                    if (!enc) sb_printf(&b, "\n");
                }
                r = read_cloud(&b, PSIMP_FORMAT_AUTO, "label", &c, &d);
                CHECKM(r == PSIMP_OK, "enc %d type %s: %d %s", enc, tn, (int)r, d.message);
                CHECK(c.count == 3 && c.labels && !c.normals);
                for (i = 0; i < 3 && c.count == 3; ++i) {
                    double lv = lt < 4 ? type_vals[lt][i] : label_vals[i];
                    CHECKM(c.xyz[3 * i] == type_vals[t][i] && c.xyz[3 * i + 1] == type_vals[t][(i + 1) % 3] &&
                           c.xyz[3 * i + 2] == type_vals[t][(i + 2) % 3], "enc %d type %s row %d: %.17g", enc, tn, i, c.xyz[3 * i]);
                    CHECKM(c.labels[i] == (int32_t)lv, "enc %d type %s label %d", enc, tn, (int)c.labels[i]);
                }
                psimp_pointcloud_free(&c);
                psimp_pointcloud_free(&c);
                sb_free(&b);
            }
}

/* Elements before and after the vertices, lists of every count and item type, a list inside the
 * vertex element (slow path), comments and obj_info, faces with uint counts. */
static void test_ply_lists_and_extra_elements(void)
{
    int enc, ct, it;
    for (enc = 0; enc < 3; ++enc)
        for (ct = 0; ct < 6; ++ct)
            for (it = 0; it < 8; it += 1) {
                sb b = {0, 0, 0};
                psimp_pointcloud c;
                psimp_mesh m;
                psimp_diag d;
                psimp_result r;
                int i, k;
                sb_printf(&b, "ply\r\nformat %s 1.0\r\ncomment hello\r\nobj_info made by hand\r\n"
                              "element camera 2\r\nproperty list %s %s view\r\nproperty double gain\r\n"
                              "element vertex 4\r\nproperty list %s %s junk\r\nproperty double x\r\nproperty float y\r\n"
                              "property double z\r\nproperty uchar nx\r\nproperty uchar ny\r\nproperty uchar nz\r\n"
                              "element face 2\r\nproperty uchar pre\r\nproperty list %s %s vertex_index\r\n"
                              "element tail 1\r\nproperty list uchar char t\r\nend_header\r\n",
                          sample_enc_name[enc], sample_type_name[ct], sample_type_name[it],
                          sample_type_name[ct], sample_type_alias[it], sample_type_alias[ct], sample_type_name[it == 6 || it == 7 ? 4 : it]);
                for (i = 0; i < 2; ++i) { /* camera rows: lists of 0 and 3 items */
                    sb_ply_value(&b, ct, i * 3, enc);
                    for (k = 0; k < i * 3; ++k) sb_ply_value(&b, it, 1 + k, enc);
                    sb_ply_value(&b, 7, 0.5, enc);
                    if (!enc) sb_printf(&b, "\n");
                }
                for (i = 0; i < 4; ++i) {
                    sb_ply_value(&b, ct, i % 3, enc);
                    for (k = 0; k < i % 3; ++k) sb_ply_value(&b, it, 2, enc);
                    sb_ply_value(&b, 7, 1000000.0 + i * 0.001, enc);
                    sb_ply_value(&b, 6, -2.5 * i, enc);
                    sb_ply_value(&b, 7, 1.0 / (i + 1), enc);
                    sb_ply_value(&b, 1, 0, enc); sb_ply_value(&b, 1, 0, enc); sb_ply_value(&b, 1, 1, enc);
                    if (!enc) sb_printf(&b, "\n");
                }
                {
                    int ft = it == 6 || it == 7 ? 4 : it;
                    sb_ply_value(&b, 1, 9, enc); sb_ply_value(&b, ct, 3, enc);
                    sb_ply_value(&b, ft, 0, enc); sb_ply_value(&b, ft, 1, enc); sb_ply_value(&b, ft, 2, enc);
                    if (!enc) sb_printf(&b, "\n");
                    sb_ply_value(&b, 1, 9, enc); sb_ply_value(&b, ct, 4, enc);
                    sb_ply_value(&b, ft, 3, enc); sb_ply_value(&b, ft, 2, enc); sb_ply_value(&b, ft, 1, enc); sb_ply_value(&b, ft, 0, enc);
                    if (!enc) sb_printf(&b, "\n");
                }
                sb_ply_value(&b, 1, 2, enc); sb_ply_value(&b, 0, -1, enc); sb_ply_value(&b, 0, -2, enc);
                r = read_cloud(&b, PSIMP_FORMAT_PLY, NULL, &c, &d);
                CHECKM(r == PSIMP_OK, "enc %d ct %d it %d: %s", enc, ct, it, d.message);
                CHECK(c.count == 4 && c.normals != NULL);
                for (i = 0; i < 4 && c.count == 4; ++i) {
                    CHECK(c.xyz[3 * i] == 1000000.0 + i * 0.001 && c.xyz[3 * i + 1] == -2.5 * i && c.xyz[3 * i + 2] == 1.0 / (i + 1));
                    CHECK(c.normals[3 * i] == 0 && c.normals[3 * i + 2] == 1);
                }
                psimp_pointcloud_free(&c);
                r = read_mesh(&b, PSIMP_FORMAT_AUTO, &m, &d);
                CHECKM(r == PSIMP_OK, "mesh enc %d ct %d it %d: %s", enc, ct, it, d.message);
                CHECK(m.vertex_count == 4 && m.face_count == 2);
                if (m.face_count == 2) {
                    CHECK(m.face_offsets[0] == 0 && m.face_offsets[1] == 3 && m.face_offsets[2] == 7);
                    CHECK(m.face_indices[0] == 0 && m.face_indices[2] == 2 && m.face_indices[3] == 3 && m.face_indices[6] == 0);
                    CHECK(m.positions[3] == 1000000.001);
                }
                psimp_mesh_free(&m);
                psimp_mesh_free(&m);
                sb_free(&b);
            }
}

/* Binary layouts of the fast paths and the generic fixed-row path, through files larger than the
 * 1 MiB read chunk, compared with the memory reader; NaN rows skipped and counted. */
static void test_ply_fast_paths_and_files(void)
{
    int layout;
    for (layout = 0; layout < 5; ++layout) {
        sb b = {0, 0, 0};
        size_t n = 150001, i, ok = 1, nan_rows = 0;
        psimp_pointcloud c1, c2;
        psimp_diag d;
        int enc = layout == 4 ? 2 : 1, t = (layout == 1 || layout == 3) ? 7 : 6;
        sb_printf(&b, "ply\nformat %s 1.0\nelement vertex %u\n", sample_enc_name[enc], (unsigned)n);
        if (layout == 2) sb_printf(&b, "property uchar intensity\n");
        sb_printf(&b, "property %s x\nproperty %s y\nproperty %s z\n", sample_type_name[t], sample_type_name[t], sample_type_name[t]);
        if (layout == 3) sb_printf(&b, "property double nx\nproperty double ny\nproperty double nz\n");
        sb_printf(&b, "end_header\n");
        for (i = 0; i < n; ++i) {
            double x = (double)i * 0.25, y = -(double)i, z = i % 1000 == 7 ? NAN : 3.0;
            if (layout == 2) sb_ply_value(&b, 1, (double)(i & 255), enc);
            sb_ply_value(&b, t, x, enc); sb_ply_value(&b, t, y, enc); sb_ply_value(&b, t, z, enc);
            if (layout == 3) { sb_ply_value(&b, 7, 0.0, enc); sb_ply_value(&b, 7, 0.6, enc); sb_ply_value(&b, 7, 0.8, enc); }
            nan_rows += z != z;
        }
        CHECK(write_file(tmp_path("fast.ply"), b.p, b.n));
        CHECK(psimp_pointcloud_read_memory(b.p, b.n, PSIMP_FORMAT_AUTO, NULL, &c1, &d) == PSIMP_OK);
        CHECKM(d.skipped == nan_rows && strstr(d.message, "skipped") != NULL, "layout %d skipped %d", layout, (int)d.skipped);
        CHECK(psimp_pointcloud_load(tmp_path("fast.ply"), NULL, &c2, &d) == PSIMP_OK);
        CHECK(d.skipped == nan_rows);
        CHECK(c1.count == n - nan_rows && c2.count == c1.count);
        if (c1.count == c2.count && c1.count == n - nan_rows) {
            size_t j = 0;
            CHECK(memcmp(c1.xyz, c2.xyz, c1.count * 3 * sizeof(double)) == 0);
            for (i = 0; i < n; ++i) {
                if (i % 1000 == 7) continue;
                ok &= c1.xyz[3 * j] == (double)i * 0.25 && c1.xyz[3 * j + 1] == -(double)i && c1.xyz[3 * j + 2] == 3.0;
                ++j;
            }
            CHECKM(ok, "layout %d values", layout);
            CHECK((layout == 3) == (c1.normals != NULL));
            if (c1.normals) CHECK(c1.normals[3 * 5 + 2] == 0.8 && c2.normals[3 * 5 + 1] == 0.6);
        }
        psimp_pointcloud_free(&c1);
        psimp_pointcloud_free(&c2);
        sb_free(&b);
        remove(tmp_path("fast.ply"));
    }
}

/* Fixed-size binary rows (the column loaders): every label type in both byte orders, with float
 * or double normals and NaN rows dropped between the kept ones; a label that does not fit int32
 * fails only on a kept row, naming that vertex; a NaN mesh vertex names its byte. */
static void test_ply_fixed_rows_labels(void)
{
    int enc, lt, nt;
    for (enc = 1; enc < 3; ++enc)
        for (lt = 0; lt < 8; ++lt)
            for (nt = 6; nt < 8; ++nt) {
                sb b = {0, 0, 0};
                size_t n = 3001, i, j = 0, ok = 1;
                psimp_pointcloud c;
                psimp_diag d;
                psimp_result r;
                sb_printf(&b, "ply\nformat %s 1.0\nelement vertex %u\nproperty uchar q\nproperty %s nz\nproperty %s label\n"
                              "property float x\nproperty float y\nproperty %s ny\nproperty float z\nproperty %s nx\nend_header\n",
                          sample_enc_name[enc], (unsigned)n, sample_type_name[nt], sample_type_name[lt], sample_type_name[nt],
                          sample_type_name[nt]);
                for (i = 0; i < n; ++i) {
                    double lab = (double)(i % 100) + (lt >= 6 ? 0.75 : 0.0) - (lt % 2 == 0 ? 50.0 : 0.0);
                    sb_ply_value(&b, 1, 9.0, enc);
                    sb_ply_value(&b, nt, 0.25, enc);
                    sb_ply_value(&b, lt, lab, enc);
                    sb_ply_value(&b, 6, (double)i, enc);
                    sb_ply_value(&b, 6, i % 7 == 3 ? INFINITY : -1.0, enc);
                    sb_ply_value(&b, nt, -0.5, enc);
                    sb_ply_value(&b, 6, i % 11 == 5 ? NAN : 2.0, enc);
                    sb_ply_value(&b, nt, (double)(i % 3), enc);
                }
                r = read_cloud(&b, PSIMP_FORMAT_PLY, "label", &c, &d);
                CHECKM(r == PSIMP_OK, "enc %d label %s normals %s: %s", enc, sample_type_name[lt], sample_type_name[nt], d.message);
                for (i = 0; i < n && r == PSIMP_OK && c.labels && c.normals; ++i) {
                    double lab = (double)(i % 100) + (lt >= 6 ? 0.75 : 0.0) - (lt % 2 == 0 ? 50.0 : 0.0);
                    if (i % 7 == 3 || i % 11 == 5) continue;
                    if (j >= c.count) { ok = 0; break; }
                    ok &= c.xyz[3 * j] == (double)i && c.xyz[3 * j + 1] == -1.0 && c.xyz[3 * j + 2] == 2.0;
                    ok &= c.normals[3 * j] == (double)(i % 3) && c.normals[3 * j + 1] == -0.5 && c.normals[3 * j + 2] == 0.25;
                    ok &= c.labels[j] == (int32_t)lab;
                    ++j;
                }
                CHECKM(ok && r == PSIMP_OK && j == c.count && d.skipped == n - c.count, "enc %d label %s normals %s",
                       enc, sample_type_name[lt], sample_type_name[nt]);
                psimp_pointcloud_free(&c);
                sb_free(&b);
            }
    for (enc = 1; enc < 3; ++enc)
        for (lt = 5; lt < 8; ++lt) { /* uint, float, double labels too large for int32 */
            int kept;
            for (kept = 0; kept < 2; ++kept) {
                sb b = {0, 0, 0};
                psimp_pointcloud c;
                psimp_diag d;
                psimp_result r;
                size_t i;
                sb_printf(&b, "ply\nformat %s 1.0\nelement vertex 2000\nproperty double x\nproperty double y\n"
                              "property double z\nproperty %s label\nend_header\n", sample_enc_name[enc], sample_type_name[lt]);
                for (i = 0; i < 2000; ++i) {
                    sb_ply_value(&b, 7, 1.0, enc);
                    sb_ply_value(&b, 7, i == 1234 && !kept ? NAN : 2.0, enc);
                    sb_ply_value(&b, 7, 3.0, enc);
                    sb_ply_value(&b, lt, i == 1234 ? 3000000000.0 : 7.0, enc);
                }
                r = read_cloud(&b, PSIMP_FORMAT_PLY, "label", &c, &d);
                if (kept) CHECKM(r == PSIMP_ERR_PARSE && d.byte_offset == 1234 && c.count == 0, "label %s: %d %s",
                                 sample_type_name[lt], (int)r, d.message);
                else CHECKM(r == PSIMP_OK && c.count == 1999 && d.skipped == 1 && c.labels[1500] == 7, "label %s: %s",
                            sample_type_name[lt], d.message);
                psimp_pointcloud_free(&c);
                sb_free(&b);
            }
        }
    for (enc = 1; enc < 3; ++enc) {
        sb b = {0, 0, 0};
        psimp_mesh m;
        psimp_diag d;
        psimp_result r;
        size_t i, head;
        sb_printf(&b, "ply\nformat %s 1.0\nelement vertex 500\nproperty short x\nproperty double y\nproperty float z\n"
                      "property uchar q\nend_header\n", sample_enc_name[enc]);
        head = b.n;
        for (i = 0; i < 500; ++i) {
            sb_ply_value(&b, 2, (double)i, enc);
            sb_ply_value(&b, 7, i == 321 ? -INFINITY : 1.5, enc);
            sb_ply_value(&b, 6, 2.5, enc);
            sb_ply_value(&b, 1, 1.0, enc);
        }
        r = read_mesh(&b, PSIMP_FORMAT_PLY, &m, &d);
        CHECKM(r == PSIMP_ERR_NONFINITE && d.byte_offset == head + 321 * 15 && strstr(d.message, "vertex 321") != NULL,
               "mesh enc %d: %d %s", enc, (int)r, d.message);
        psimp_mesh_free(&m);
        sb_free(&b);
    }
}

static void test_pointcloud_save_roundtrip(void)
{
    int ascii;
    for (ascii = 0; ascii < 2; ++ascii) {
        psimp_pointcloud c, r2;
        size_t n = 1000, i;
        uint8_t *rgb = (uint8_t *)malloc(3 * n);
        psimp_diag d;
        psimp_read_options o = psimp_read_options_default();
        memset(&c, 0, sizeof(c));
        c.count = n;
        c.xyz = (double *)malloc(3 * n * sizeof(double));
        c.normals = (double *)malloc(3 * n * sizeof(double));
        c.labels = (int32_t *)malloc(n * sizeof(int32_t));
        c.classification = (uint8_t *)malloc(n);
        test_seed(99);
        for (i = 0; i < 3 * n; ++i) { c.xyz[i] = test_range(-1e7, 1e7); c.normals[i] = test_range(-1, 1); rgb[i] = (uint8_t)i; }
        c.xyz[0] = 5e-324; c.xyz[1] = -0.0; c.xyz[2] = 1.7976931348623157e308;
        for (i = 0; i < n; ++i) { c.labels[i] = (int32_t)i - 500; c.classification[i] = (uint8_t)(i % 32); }
        c.labels[1] = -2147483647 - 1;
        CHECK(psimp_pointcloud_save_ply(tmp_path(ascii ? "save_a.ply" : "save_b.ply"), &c, rgb, ascii, &d) == PSIMP_OK);
        o.label_property = "label";
        CHECK(psimp_pointcloud_load(tmp_path(ascii ? "save_a.ply" : "save_b.ply"), &o, &r2, &d) == PSIMP_OK);
        CHECK(r2.count == n && r2.normals && r2.labels);
        if (r2.count == n && r2.normals && r2.labels) {
            CHECK(memcmp(r2.xyz, c.xyz, 3 * n * sizeof(double)) == 0);
            CHECK(memcmp(r2.normals, c.normals, 3 * n * sizeof(double)) == 0);
            CHECK(memcmp(r2.labels, c.labels, n * sizeof(int32_t)) == 0);
        }
        psimp_pointcloud_free(&r2);
        free(c.xyz); free(c.normals); free(c.labels); free(c.classification); free(rgb);
    }
}

/* Faces before vertices, faces of 0..2 vertices dropped and counted, a long label name. */
static void test_ply_face_order_and_degenerate(void)
{
    const char *t = "ply\nformat ascii 1.0\nelement face 3\nproperty list uchar uint vertex_indices\n"
                    "element vertex 3\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
                    "3 0 1 2\n2 0 1\n0\n0 0 0\n1 0 0\n0 1 0\n";
    psimp_mesh m;
    psimp_pointcloud c;
    psimp_diag d;
    psimp_read_options o = psimp_read_options_default();
    CHECK(psimp_mesh_read_memory(t, strlen(t), PSIMP_FORMAT_PLY, NULL, &m, &d) == PSIMP_OK);
    CHECK(m.face_count == 1 && m.vertex_count == 3 && d.skipped == 2 && m.face_offsets[1] == 3 && m.positions[3] == 1);
    psimp_mesh_free(&m);
    o.label_property = "a_label_name_that_is_much_longer_than_sixty_three_characters_in_total_x";
    CHECK(psimp_pointcloud_read_memory(t, strlen(t), PSIMP_FORMAT_PLY, &o, &c, &d) == PSIMP_ERR_NOT_FOUND);
    CHECK(psimp_pointcloud_read_memory(t, strlen(t), PSIMP_FORMAT_PLY, NULL, &c, &d) == PSIMP_OK && c.count == 3);
    psimp_pointcloud_free(&c);
    CHECK(psimp_pointcloud_save_ply(NULL, &c, NULL, 0, &d) == PSIMP_ERR_INVALID_ARGUMENT);
    c.count = 3;
    c.xyz = NULL;
    CHECK(psimp_pointcloud_save_ply(tmp_path("x.ply"), &c, NULL, 0, &d) == PSIMP_ERR_INVALID_ARGUMENT);
}

/* ======================= meshes and OBJ ======================= */
static void make_mesh(psimp_mesh *m)
{
    static double pos[] = {654321.0011, 5432109.0022, 12.5, 654322.1, 5432109.3, 12.5, 654322.0, 5432110.0, 20.0,
                           654321.0, 5432110.0, 20.0, 654321.5, 5432109.5, 25.123456789012};
    static psimp_index off[] = {0, 3, 7, 12};
    static psimp_index idx[] = {0, 1, 2, 0, 2, 3, 4, 4, 3, 2, 1, 0};
    static psimp_index fg[] = {0, 1, 0};
    static psimp_mesh_group g[2];
    memset(m, 0, sizeof(*m));
    memset(g, 0, sizeof(g));
    strcpy(g[0].name, "building_0_roof");
    strcpy(g[1].name, "building_0_wall");
    m->vertex_count = 5; m->positions = pos;
    m->face_count = 3; m->face_offsets = off; m->face_indices = idx;
    m->face_group = fg; m->group_count = 2; m->groups = g;
}
static int same_faces(const psimp_mesh *a, const psimp_mesh *b)
{
    size_t f;
    if (a->face_count != b->face_count || a->vertex_count != b->vertex_count) return 0;
    if (memcmp(a->positions, b->positions, 3 * a->vertex_count * sizeof(double)) != 0) return 0;
    for (f = 0; f <= a->face_count; ++f) if (a->face_offsets[f] != b->face_offsets[f]) return 0;
    for (f = 0; f < a->face_offsets[a->face_count]; ++f) if (a->face_indices[f] != b->face_indices[f]) return 0;
    return 1;
}
static void test_mesh_save_roundtrip(void)
{
    psimp_mesh m, r;
    psimp_diag d;
    const char *paths[3] = {"mesh.obj", "mesh_b.ply", "mesh_a.ply"};
    int k;
    make_mesh(&m);
    for (k = 0; k < 3; ++k) {
        char path[256];
        strcpy(path, tmp_path(paths[k]));
        CHECK(psimp_mesh_save(path, &m, k == 2, &d) == PSIMP_OK);
        CHECKM(psimp_mesh_load(path, NULL, &r, &d) == PSIMP_OK, "%s: %s", path, d.message);
        CHECKM(same_faces(&m, &r), "%s", path);
        if (k == 0) {
            CHECK(r.group_count == 2 && r.face_group);
            if (r.group_count == 2 && r.face_group) {
                CHECK(!strcmp(r.groups[0].name, "building_0_roof") && !strcmp(r.groups[1].name, "building_0_wall"));
                CHECK(r.face_group[0] == 0 && r.face_group[1] == 1 && r.face_group[2] == 0);
            }
        }
        psimp_mesh_free(&r);
    }
    CHECK(psimp_mesh_save(tmp_path("mesh.stl"), &m, 0, &d) == PSIMP_ERR_UNSUPPORTED);
    m.face_indices = NULL;
    CHECK(psimp_mesh_save(tmp_path("mesh2.obj"), &m, 0, &d) == PSIMP_ERR_INVALID_ARGUMENT);
    {   /* a face with 300 vertices needs a uint list count */
        psimp_mesh big;
        double *pos = (double *)malloc(300 * 3 * sizeof(double));
        psimp_index off[2] = {0, 300}, idx[300];
        size_t i;
        memset(&big, 0, sizeof(big));
        for (i = 0; i < 300; ++i) { pos[3 * i] = cos(i * 0.02); pos[3 * i + 1] = sin(i * 0.02); pos[3 * i + 2] = 0; idx[i] = (psimp_index)i; }
        big.vertex_count = 300; big.positions = pos; big.face_count = 1; big.face_offsets = off; big.face_indices = idx;
        CHECK(psimp_mesh_save(tmp_path("big.ply"), &big, 0, &d) == PSIMP_OK);
        CHECK(psimp_mesh_load(tmp_path("big.ply"), NULL, &r, &d) == PSIMP_OK && same_faces(&big, &r));
        psimp_mesh_free(&r);
        free(pos);
    }
}

static void test_obj_forms(void)
{
    const char *text = "# comment\nmtllib x.mtl\no thing\nv 0 0 0\nv 1 0 0 1.0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1 0.2 0.3 0.4\n"
                       "vt 0 0\nvn 0 0 1\nvp 1\nf 1 2 3\ns 1\nusemtl red\nf 1/1 3/1 4/1\ng roof part\n"
                       "f 1/1/1 2/1/1 3/1/1 4/1/1 5/1/1   # pentagon\nf -5//1 -4//1 -1//1\nl 1 2\ng\nf 1 2\nf 2 3 4\n";
    psimp_mesh m;
    psimp_pointcloud c;
    psimp_diag d;
    CHECK(psimp_mesh_read_memory(text, strlen(text), PSIMP_FORMAT_AUTO, NULL, &m, &d) == PSIMP_OK);
    CHECK(m.vertex_count == 5 && m.face_count == 5 && d.skipped == 1);
    if (m.face_count == 5) {
        CHECK(m.face_offsets[2] == 6 && m.face_offsets[3] == 11 && m.face_offsets[5] == 17);
        CHECK(m.face_indices[11] == 0 && m.face_indices[12] == 1 && m.face_indices[13] == 4);
        /* faces before the first `g` and after an empty `g` go to the group "default" */
        CHECK(m.group_count == 2 && m.face_group && !strcmp(m.groups[0].name, "default") &&
              !strcmp(m.groups[1].name, "roof part"));
        if (m.face_group) CHECK(m.face_group[0] == 0 && m.face_group[1] == 0 && m.face_group[2] == 1 &&
                                m.face_group[3] == 1 && m.face_group[4] == 0);
        CHECK(m.positions[13] == 0.5 && m.positions[14] == 1);
    }
    psimp_mesh_free(&m);
    CHECK(psimp_pointcloud_read_memory(text, strlen(text), PSIMP_FORMAT_OBJ, NULL, &c, &d) == PSIMP_OK && c.count == 5);
    psimp_pointcloud_free(&c);
    CHECK(psimp_mesh_read_memory("", 0, PSIMP_FORMAT_OBJ, NULL, &m, &d) == PSIMP_OK && m.vertex_count == 0 &&
          m.face_count == 0 && m.face_offsets && m.face_offsets[0] == 0);
    psimp_mesh_free(&m);
}

/* Many groups, revisited out of order (the name table), and "default" named explicitly. */
static void test_obj_many_groups(void)
{
    sb b = {0, 0, 0};
    psimp_mesh m;
    psimp_diag d;
    int k, ok = 1;
    sb_printf(&b, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\ng default\nf 1 2 3\n");
    for (k = 0; k < 3000; ++k) sb_printf(&b, "g building_%d_roof\nf 1 2 3\ng building_%d_roof\nf 3 2 1\n", k, (k * 7) % (k + 1));
    CHECK(psimp_mesh_read_memory(b.p, b.n, PSIMP_FORMAT_OBJ, NULL, &m, &d) == PSIMP_OK);
    CHECK(m.face_count == 2 + 6000 && m.group_count == 3001);
    if (m.face_count == 6002 && m.group_count == 3001) {
        CHECK(m.face_group[0] == 0 && m.face_group[1] == 0 && !strcmp(m.groups[0].name, "default"));
        for (k = 0; k < 3000; ++k) {
            char name[64];
            snprintf(name, sizeof(name), "building_%d_roof", k);
            ok &= !strcmp(m.groups[m.face_group[2 + 2 * k]].name, name);
            snprintf(name, sizeof(name), "building_%d_roof", (k * 7) % (k + 1));
            ok &= !strcmp(m.groups[m.face_group[3 + 2 * k]].name, name);
        }
        CHECK(ok);
    }
    psimp_mesh_free(&m);
    sb_free(&b);
}

/* ======================= XYZ ======================= */
static void test_xyz(void)
{
    const char *a = "# x y z\n\n1 2 3\n4.5\t5.5 6.5   # c\r\n-1e3,2e-3,0\nnan 1 2\n7;8;9\n";
    const char *b = "1 2 3 0 0 1\n4 5 6 0 1 0\n";
    psimp_pointcloud c;
    psimp_diag d;
    CHECK(psimp_pointcloud_read_memory(a, strlen(a), PSIMP_FORMAT_XYZ, NULL, &c, &d) == PSIMP_OK);
    CHECK(c.count == 4 && !c.normals && d.skipped == 1);
    if (c.count == 4) CHECK(c.xyz[3] == 4.5 && c.xyz[6] == -1000 && c.xyz[7] == 0.002 && c.xyz[11] == 9);
    psimp_pointcloud_free(&c);
    CHECK(psimp_pointcloud_read_memory(b, strlen(b), PSIMP_FORMAT_AUTO, NULL, &c, &d) == PSIMP_OK);
    CHECK(c.count == 2 && c.normals && c.normals[5] == 0 && c.normals[4] == 1);
    psimp_pointcloud_free(&c);
    CHECK(psimp_pointcloud_read_memory("1 2 3\n4 5\n", 10, PSIMP_FORMAT_XYZ, NULL, &c, &d) == PSIMP_ERR_PARSE && d.line == 2);
    CHECK(psimp_pointcloud_read_memory("1 2 3\n4 5 x\n", 12, PSIMP_FORMAT_XYZ, NULL, &c, &d) == PSIMP_ERR_PARSE && d.line == 2);
    CHECK(psimp_pointcloud_read_memory("1 2\n", 4, PSIMP_FORMAT_XYZ, NULL, &c, &d) == PSIMP_ERR_PARSE && d.line == 1);
    CHECK(psimp_pointcloud_read_memory("", 0, PSIMP_FORMAT_XYZ, NULL, &c, &d) == PSIMP_OK && c.count == 0 && !c.xyz);
    {   /* through a file, with one 3 MB comment line crossing chunk borders */
        sb t = {0, 0, 0};
        size_t i;
        sb_printf(&t, "1 2 3\n#");
        for (i = 0; i < 3000000; ++i) sb_put(&t, "x", 1);
        sb_printf(&t, "\n4 5 6\n");
        CHECK(write_file(tmp_path("long.xyz"), t.p, t.n));
        CHECK(psimp_pointcloud_load(tmp_path("long.xyz"), NULL, &c, &d) == PSIMP_OK && c.count == 2 && c.xyz[5] == 6);
        psimp_pointcloud_free(&c);
        sb_free(&t);
        remove(tmp_path("long.xyz"));
    }
}

/* ======================= LAS ======================= */
static void test_las_versions_and_formats(void)
{
    double xyz[12] = {500001.5, 5000002.25, 101.0, 500003.0, 5000004.0, 99.5, 499999.0, 4999999.0, 100.0,
                      500000.001, 5000000.002, 100.003};
    unsigned char cls[4] = {2, 6, 9, 31};
    int v, f, extra;
    for (v = 0; v <= 4; ++v)
        for (f = 0; f <= 10; ++f)
            for (extra = 0; extra < 2; ++extra) {
                sb b = {0, 0, 0};
                psimp_pointcloud c;
                psimp_diag d;
                psimp_read_options o = psimp_read_options_default();
                size_t i;
                if ((v < 4 && f > 5) || (v < 2 && f > 1) || (v == 2 && f > 3)) continue;
                cls[3] = f >= 6 ? 200 : 31;
                sample_las(&b, v, f, 4, xyz, cls, extra ? sample_las_min[f] + 7 : 0,
                           v == 4 && extra ? 0 : 4, 4);
                CHECKM(psimp_pointcloud_read_memory(b.p, b.n, PSIMP_FORMAT_AUTO, NULL, &c, &d) == PSIMP_OK,
                       "1.%d format %d: %s", v, f, d.message);
                CHECK(c.count == 4 && c.classification);
                for (i = 0; i < 4 && c.count == 4; ++i) {
                    CHECKM(fabs(c.xyz[3 * i] - xyz[3 * i]) < 1e-9 && fabs(c.xyz[3 * i + 1] - xyz[3 * i + 1]) < 1e-9 &&
                           fabs(c.xyz[3 * i + 2] - xyz[3 * i + 2]) < 1e-9, "1.%d f%d point %d", v, f, (int)i);
                    CHECK(c.classification[i] == cls[i]);
                }
                psimp_pointcloud_free(&c);
                psimp_read_options_drop_las_class(&o, 2);
                psimp_read_options_drop_las_class(&o, cls[3]);
                CHECK(psimp_pointcloud_read_memory(b.p, b.n, PSIMP_FORMAT_LAS, &o, &c, &d) == PSIMP_OK);
                CHECK(c.count == 2 && c.classification && c.classification[0] == 6 && c.classification[1] == 9);
                psimp_pointcloud_free(&c);
                if (v == 4 && f == 6 && !extra) {
                    CHECK(write_file(tmp_path("a.las"), b.p, b.n));
                    CHECK(psimp_pointcloud_load(tmp_path("a.las"), NULL, &c, &d) == PSIMP_OK && c.count == 4);
                    psimp_pointcloud_free(&c);
                    CHECK(write_file(tmp_path("a.laz"), b.p, b.n));
                    /* the content decides: an uncompressed file named .laz reads as LAS */
                    CHECK(psimp_pointcloud_load(tmp_path("a.laz"), NULL, &c, &d) == PSIMP_OK && c.count == 4);
                    psimp_pointcloud_free(&c);
                }
                sb_free(&b);
            }
}

static int read_units(const sb *f, double *u, double *z)
{
    psimp_pointcloud c;
    psimp_diag d;
    int ok = psimp_pointcloud_read_memory(f->p, f->n, PSIMP_FORMAT_AUTO, NULL, &c, &d) == PSIMP_OK && c.count == 2 &&
             fabs(c.xyz[0] - 500001.5) < 1e-9;
    *u = c.unit_metres;
    *z = c.z_unit_metres;
    if (ok) psimp_pointcloud_free(&c);
    return ok;
}

/* The linear units a LAS coordinate system declares: GeoTIFF keys, WKT (PROJCS and VERT_CS, the
 * geographic CRS's degree inside ignored), codes not known or a broken VLR area leave them
 * undeclared and the points readable. */
static void test_las_units(void)
{
    static const char wkt[] =
        "COMPD_CS[\"NAD83 / Oregon GIC Lambert (ft) + NAVD88 height (ftUS)\",PROJCS[\"NAD83 / Oregon GIC Lambert (ft)\","
        "GEOGCS[\"NAD83\",DATUM[\"North_American_Datum_1983\",SPHEROID[\"GRS 1980\",6378137,298.257222101]],"
        "UNIT[\"degree\",0.0174532925199433]],PROJECTION[\"Lambert_Conformal_Conic_2SP\"],"
        "PARAMETER[\"standard_parallel_1\",43],UNIT[\"foot\",0.3048,AUTHORITY[\"EPSG\",\"9002\"]]],"
        "VERT_CS[\"NAVD88 height (ftUS)\",VERT_DATUM[\"North American Vertical Datum 1988\",2005],"
        "UNIT[\"US survey foot\",0.304800609601219]]]";
    sb v = {0, 0, 0}, f = {0, 0, 0};
    double u, z;
    sample_geokeys(&v, 3076, 9003, 4099, 9001); /* US survey feet, heights in metres */
    sample_las_vlrs(&f, v.p, v.n, 1);
    CHECK(read_units(&f, &u, &z) && u == 1200.0 / 3937.0 && z == 1.0);
    sb_free(&f); v.n = 0;
    sample_vlr_head(&v, "LASF_Projection", 2112, sizeof wkt);
    sb_put(&v, wkt, sizeof wkt);
    sample_las_vlrs(&f, v.p, v.n, 1);
    CHECKM(read_units(&f, &u, &z) && u == 0.3048 && z == 0.304800609601219, "wkt: %.15g %.15g", u, z);
    sb_free(&f); v.n = 0;
    sample_geokeys(&v, 3076, 9099, 1024, 1); /* a unit code we do not know: undeclared, not refused */
    sample_las_vlrs(&f, v.p, v.n, 1);
    CHECK(read_units(&f, &u, &z) && u == 0.0 && z == 0.0);
    sb_free(&f); v.n = 0;
    sample_vlr_head(&v, "LASF_Projection", 34735, 60000); /* runs past the point data */
    sample_las_vlrs(&f, v.p, v.n, 1);
    CHECK(read_units(&f, &u, &z) && u == 0.0);
    sb_free(&f);
    sb_free(&v);
    {   /* the units follow a scale; a mesh scales the same */
        double xyz[3] = {10.0, 20.0, 30.0}, uu[2];
        psimp_pointcloud c;
        memset(&c, 0, sizeof c);
        c.count = 1; c.xyz = xyz; c.unit_metres = 0.3048;
        psimp_pointcloud_units(&c, 0.0, uu);
        CHECK(uu[0] == 0.3048 && uu[1] == 0.3048);
        psimp_pointcloud_units(&c, 2.0, uu);
        CHECK(uu[0] == 2.0 && uu[1] == 2.0);
        psimp_pointcloud_scale(&c, 0.3048, 0.3048);
        CHECK(c.unit_metres == 1.0 && c.z_unit_metres == 1.0 && xyz[0] == 10.0 * 0.3048 && xyz[2] == 30.0 * 0.3048);
        psimp_pointcloud_units(NULL, 0.0, uu);
        CHECK(uu[0] == 1.0 && uu[1] == 1.0);
    }
}

/* Return number and number of returns: 3 bits each in byte 14 for formats 0-5 (bits 6-7 are the
 * scan direction and edge flags, which must not leak in), 4 bits each for formats 6-10. */
static void test_las_returns(void)
{
    double xyz[6] = {500001.5, 5000002.25, 101.0, 500003.0, 5000004.0, 99.5};
    unsigned char cls[2] = {2, 6};
    int f;
    for (f = 0; f <= 10; ++f) {
        sb b = {0, 0, 0};
        psimp_pointcloud c;
        psimp_diag d;
        size_t rec0 = (f >= 6 ? 375u : 235u) + 54u, rl = sample_las_min[f];
        sample_las(&b, f >= 6 ? 4 : 3, f, 2, xyz, cls, 0, 2, 2);
        if (f < 6) { b.p[rec0 + 14] = 0xEB; b.p[rec0 + rl + 14] = 0x0F; } /* 3 of 5; 7 of 1 */
        else { b.p[rec0 + 14] = 0xF3; b.p[rec0 + rl + 14] = 0x2C; }
        CHECKM(psimp_pointcloud_read_memory(b.p, b.n, PSIMP_FORMAT_LAS, NULL, &c, &d) == PSIMP_OK, "f%d: %s", f, d.message);
        CHECKM(c.count == 2 && c.returns, "format %d", f);
        if (c.count == 2 && c.returns) {
            CHECKM(c.returns[0] == (f < 6 ? 0x53 : 0xF3), "format %d: %02x", f, c.returns[0]);
            CHECKM(c.returns[1] == (f < 6 ? 0x17 : 0x2C), "format %d: %02x", f, c.returns[1]);
        }
        psimp_pointcloud_free(&c);
        CHECK(c.returns == NULL);
        sb_free(&b);
    }
}

/* ======================= bad inputs ======================= */
typedef struct bad_case { const char *name; sb data; psimp_file_format fmt; int mesh; psimp_result expect; size_t line; const char *label; } bad_case;

static void run_bad(bad_case *c)
{
    psimp_diag d;
    psimp_result r;
    psimp_pointcloud pc;
    psimp_mesh m;
    psimp_read_options o = psimp_read_options_default();
    o.label_property = c->label;
    io_max_alloc = 0;
    if (c->mesh) {
        r = read_mesh(&c->data, c->fmt, &m, &d);
        CHECK(m.vertex_count == 0 && m.positions == NULL && m.face_offsets == NULL);
        psimp_mesh_free(&m);
    } else {
        r = read_cloud(&c->data, c->fmt, c->label, &pc, &d);
        CHECK(pc.count == 0 && pc.xyz == NULL);
        psimp_pointcloud_free(&pc);
    }
    CHECKM(r == c->expect, "%s: got %d (%s), expected %d", c->name, (int)r, d.message, (int)c->expect);
    {   /* the file reader (1000-byte refills) gives the same answer */
        static const char *const ext[5] = {"dat", "ply", "obj", "xyz", "las"};
        char name[32];
        psimp_diag d2;
        psimp_result r2;
        snprintf(name, sizeof(name), "bad.%s", ext[c->fmt]);
        CHECK(write_file(tmp_path(name), c->data.p, c->data.n));
        if (c->mesh) { r2 = psimp_mesh_load(tmp_path(name), NULL, &m, &d2); psimp_mesh_free(&m); }
        else { r2 = psimp_pointcloud_load(tmp_path(name), &o, &pc, &d2); psimp_pointcloud_free(&pc); }
        CHECKM(r2 == r, "%s: file reader gave %d (%s)", c->name, (int)r2, d2.message);
        CHECKM(d2.line == d.line, "%s: file reader line %d vs %d", c->name, (int)d2.line, (int)d.line);
        remove(tmp_path(name));
    }
    CHECKM(d.message[0] != '\0', "%s: no message", c->name);
    if (c->line) CHECKM(d.line == c->line, "%s: line %d, expected %d (%s)", c->name, (int)d.line, (int)c->line, d.message);
    /* nothing bigger than a small multiple of the input (plus the header scratch) */
    CHECKM(io_max_alloc <= 4096 + 64 * c->data.n, "%s: allocated %lu bytes for a %lu-byte input", c->name,
           (unsigned long)io_max_alloc, (unsigned long)c->data.n);
    sb_free(&c->data);
}

static sb text_sb(const char *t) { sb b = {0, 0, 0}; sb_put(&b, t, strlen(t)); return b; }

static sb binary_ply(int count_lie, int truncate, int bad_index, int list_lie)
{
    sb b = {0, 0, 0};
    int i;
    sb_printf(&b, "ply\nformat binary_little_endian 1.0\nelement vertex %u\nproperty float x\nproperty float y\nproperty float z\n"
                  "element face 1\nproperty list uchar int vertex_indices\nend_header\n", count_lie ? 4000000000u : 3u);
    for (i = 0; i < 9; ++i) sb_ply_value(&b, 6, i, 1);
    sb_ply_value(&b, 1, list_lie ? 250 : 3, 1);
    sb_ply_value(&b, 4, 0, 1); sb_ply_value(&b, 4, 1, 1); sb_ply_value(&b, 4, bad_index ? 3 : 2, 1);
    if (truncate) b.n -= 7;
    return b;
}

static void test_bad_inputs(void)
{
    bad_case cases[64];
    int n = 0, i;
    double xyz[6] = {500000, 5000000, 100, 500001, 5000001, 101};
    unsigned char cls[2] = {2, 3};
#define BAD(nm, dat, f, me, ex, ln, lab) do { if (n >= (int)(sizeof(cases) / sizeof(cases[0]))) abort(); cases[n].name = nm; cases[n].data = dat; cases[n].fmt = f; cases[n].mesh = me; \
    cases[n].expect = ex; cases[n].line = ln; cases[n].label = lab; ++n; } while (0)
    BAD("empty ply", text_sb(""), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 1, NULL);
    BAD("empty ply mesh", text_sb(""), PSIMP_FORMAT_PLY, 1, PSIMP_ERR_PARSE, 1, NULL);
    BAD("no magic", text_sb("plx\nformat ascii 1.0\nend_header\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 1, NULL);
    BAD("unknown type flaot", text_sb("ply\nformat ascii 1.0\nelement vertex 1\nproperty flaot x\nend_header\n1\n"),
        PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 4, NULL);
    BAD("bad format", text_sb("ply\nformat binary_middle_endian 1.0\nelement vertex 1\nproperty float x\nend_header\n"),
        PSIMP_FORMAT_PLY, 0, PSIMP_ERR_UNSUPPORTED, 2, NULL);
    BAD("no format", text_sb("ply\nelement vertex 0\nproperty float x\nend_header\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 0, NULL);
    BAD("no end_header", text_sb("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 4, NULL);
    BAD("property before element", text_sb("ply\nformat ascii 1.0\nproperty float x\nend_header\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 3, NULL);
    BAD("unknown keyword", text_sb("ply\nformat ascii 1.0\nelemnt vertex 1\nend_header\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 3, NULL);
    BAD("negative count", text_sb("ply\nformat ascii 1.0\nelement vertex -1\nend_header\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 3, NULL);
    BAD("float list count", text_sb("ply\nformat ascii 1.0\nelement vertex 0\nproperty list float int x\nend_header\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 4, NULL);
    BAD("no x", text_sb("ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nproperty float z\nend_header\n1 2\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_NOT_FOUND, 0, NULL);
    BAD("no vertex element", text_sb("ply\nformat ascii 1.0\nelement point 1\nproperty float x\nend_header\n1\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_NOT_FOUND, 0, NULL);
    BAD("missing label", text_sb("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n"),
        PSIMP_FORMAT_PLY, 0, PSIMP_ERR_NOT_FOUND, 0, "segment_index");
    BAD("ascii garbage", text_sb("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 five 6\n"),
        PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 9, NULL);
    BAD("ascii truncated", text_sb("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5\n"),
        PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 0, NULL);
    BAD("ascii absurd count", text_sb("ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n"),
        PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 0, NULL);
    BAD("ascii absurd list", text_sb("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                     "element face 1\nproperty list uint int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n4000000000 0 1 2\n"),
        PSIMP_FORMAT_PLY, 1, PSIMP_ERR_PARSE, 0, NULL);
    BAD("ascii face out of range", text_sb("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                           "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"),
        PSIMP_FORMAT_PLY, 1, PSIMP_ERR_PARSE, 0, NULL);
    BAD("ascii face negative", text_sb("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n"),
        PSIMP_FORMAT_PLY, 1, PSIMP_ERR_PARSE, 0, NULL);
    BAD("mesh nan vertex", text_sb("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                   "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"),
        PSIMP_FORMAT_PLY, 1, PSIMP_ERR_NONFINITE, 0, NULL);
    BAD("binary 4e9 vertices in a small file", binary_ply(1, 0, 0, 0), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 0, NULL);
    BAD("binary 4e9 vertices mesh", binary_ply(1, 0, 0, 0), PSIMP_FORMAT_PLY, 1, PSIMP_ERR_PARSE, 0, NULL);
    BAD("binary truncated", binary_ply(0, 1, 0, 0), PSIMP_FORMAT_PLY, 1, PSIMP_ERR_PARSE, 0, NULL);
    BAD("binary face out of range", binary_ply(0, 0, 1, 0), PSIMP_FORMAT_PLY, 1, PSIMP_ERR_PARSE, 0, NULL);
    BAD("binary list count lies", binary_ply(0, 0, 0, 1), PSIMP_FORMAT_PLY, 1, PSIMP_ERR_PARSE, 0, NULL);
    BAD("obj garbage", text_sb("v 0 0 0\nv 1 0 zero\n"), PSIMP_FORMAT_OBJ, 1, PSIMP_ERR_PARSE, 2, NULL);
    BAD("obj short v", text_sb("v 0 0 0\n\nv 1 0\n"), PSIMP_FORMAT_OBJ, 0, PSIMP_ERR_PARSE, 3, NULL);
    BAD("obj index 0", text_sb("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), PSIMP_FORMAT_OBJ, 1, PSIMP_ERR_PARSE, 4, NULL);
    BAD("obj index too big", text_sb("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"), PSIMP_FORMAT_OBJ, 1, PSIMP_ERR_PARSE, 4, NULL);
    BAD("obj negative too far", text_sb("v 0 0 0\nv 1 0 0\nv 0 1 0\n# c\nf -1 -2 -4\n"), PSIMP_FORMAT_OBJ, 1, PSIMP_ERR_PARSE, 5, NULL);
    BAD("obj huge index", text_sb("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n"), PSIMP_FORMAT_OBJ, 1, PSIMP_ERR_PARSE, 4, NULL);
    BAD("obj mesh inf", text_sb("v 0 0 0\nv 1 inf 0\n"), PSIMP_FORMAT_OBJ, 1, PSIMP_ERR_NONFINITE, 2, NULL);
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0); b.n -= 5;
      BAD("las truncated", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_PARSE, 0, NULL); }
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 4000000000u, 0);
      BAD("las lying count", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_PARSE, 0, NULL); }
    { sb b = {0, 0, 0}; sample_las(&b, 4, 6, 2, xyz, cls, 0, 0, 0x7fffffffffffffffull);
      BAD("las 1.4 lying 64-bit count", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_PARSE, 0, NULL); }
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0); b.p[104] |= 0x80;
      BAD("laz without its VLR", b, PSIMP_FORMAT_AUTO, 0, PSIMP_ERR_PARSE, 0, NULL); }
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0); b.p[104] = 11;
      BAD("las format 11", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_UNSUPPORTED, 0, NULL); }
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0); b.p[105] = 19; b.p[106] = 0;
      BAD("las short record", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_PARSE, 0, NULL); }
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0); memset(b.p + 131, 0, 8);
      BAD("las zero scale", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_PARSE, 0, NULL); }
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0); b.n = 100;
      BAD("las short header", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_PARSE, 0, NULL); }
    for (i = 0; i < n; ++i) run_bad(&cases[i]);
#undef BAD
}

static void test_bad_inputs_more(void)
{
    bad_case cases[32];
    int n = 0, i;
    double xyz[6] = {500000, 5000000, 100, 500001, 5000001, 101};
    unsigned char cls[2] = {2, 3};
#define BAD(nm, dat, f, me, ex, ln, lab) do { if (n >= (int)(sizeof(cases) / sizeof(cases[0]))) abort(); cases[n].name = nm; cases[n].data = dat; cases[n].fmt = f; cases[n].mesh = me; \
    cases[n].expect = ex; cases[n].line = ln; cases[n].label = lab; ++n; } while (0)
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0); b.p[25] = 9;
      BAD("las version 1.9", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_UNSUPPORTED, 0, NULL); }
    { sb b = {0, 0, 0}; sample_las(&b, 2, 1, 2, xyz, cls, 0, 2, 0); b.p[96] = 0xff; b.p[97] = 0xff; b.p[98] = 0xff;
      BAD("las offset past end", b, PSIMP_FORMAT_LAS, 0, PSIMP_ERR_PARSE, 0, NULL); }
    BAD("empty las", text_sb(""), PSIMP_FORMAT_LAS, 0, PSIMP_ERR_PARSE, 0, NULL);
    BAD("label out of int32", text_sb("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
                                      "property uint label\nend_header\n1 2 3 4000000000\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 0, "label");
    BAD("list x", text_sb("ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar float x\nproperty float y\nproperty float z\nend_header\n1 1 2 3\n"),
        PSIMP_FORMAT_PLY, 0, PSIMP_ERR_UNSUPPORTED, 0, NULL);
    BAD("face without indices", text_sb("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
                                        "element face 1\nproperty int a\nend_header\n1 2 3\n5\n"), PSIMP_FORMAT_PLY, 1, PSIMP_ERR_NOT_FOUND, 0, NULL);
    BAD("element without count", text_sb("ply\nformat ascii 1.0\nelement vertex\nend_header\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 3, NULL);
    BAD("huge count text", text_sb("ply\nformat ascii 1.0\nelement vertex 99999999999999999999999\nend_header\n"), PSIMP_FORMAT_PLY, 0, PSIMP_ERR_PARSE, 3, NULL);
    for (i = 0; i < n; ++i) run_bad(&cases[i]);
#undef BAD
}

/* A file that is not there, and the reader of each kind on the LAZ extension. */
static void test_files_missing(void)
{
    psimp_pointcloud c;
    psimp_mesh m;
    psimp_diag d;
    CHECK(psimp_pointcloud_load(tmp_path("missing.ply"), NULL, &c, &d) == PSIMP_ERR_IO && c.count == 0);
    CHECK(psimp_mesh_load(tmp_path("missing.obj"), NULL, &m, &d) == PSIMP_ERR_IO && m.vertex_count == 0);
    CHECK(psimp_pointcloud_load(tmp_path("x.LAZ"), NULL, &c, &d) == PSIMP_ERR_IO && c.count == 0);
    {   /* a directory opens on Linux but cannot be read */
        psimp_segment2 *s;
        size_t n;
        CHECK(psimp_pointcloud_load(tmp_dir, NULL, &c, &d) == PSIMP_ERR_IO && c.count == 0 && d.message[0]);
        CHECK(psimp_segments_load_text(tmp_dir, NULL, &s, &n, &d) == PSIMP_ERR_IO && n == 0 && s == NULL);
    }
    CHECK(write_file(tmp_path("empty.ply"), "", 0));
    CHECK(psimp_pointcloud_load(tmp_path("empty.ply"), NULL, &c, &d) == PSIMP_ERR_PARSE);
    CHECK(write_file(tmp_path("empty.xyz"), "", 0));
    CHECK(psimp_pointcloud_load(tmp_path("empty.xyz"), NULL, &c, &d) == PSIMP_OK && c.count == 0);
    CHECK(psimp_pointcloud_read_memory(NULL, 5, PSIMP_FORMAT_PLY, NULL, &c, &d) == PSIMP_ERR_INVALID_ARGUMENT);
    /* an unknown extension sniffs the content */
    {
        const char *t = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
        CHECK(write_file(tmp_path("points.dat"), t, strlen(t)));
    }
    CHECK(psimp_pointcloud_load(tmp_path("points.dat"), NULL, &c, &d) == PSIMP_OK && c.count == 1 && c.xyz[2] == 3);
    psimp_pointcloud_free(&c);
}

/* ======================= fault injection ======================= */
static void test_fault_injection(void)
{
    sb ply = {0, 0, 0}, bin = {0, 0, 0}, las = {0, 0, 0};
    const char *obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\ng a\nf 1 3 4\ng b\nf 1 2 3 4\ng a\nf 4 3 2\n";
    const char *xyz = "1 2 3 0 0 1\n4 5 6 0 1 0\n7 8 9 1 0 0\n";
    double pts[6] = {500000, 5000000, 100, 500001, 5000001, 101};
    unsigned char cls[2] = {2, 3};
    psimp_result r;
    psimp_pointcloud c;
    psimp_mesh m;
    psimp_read_options o = psimp_read_options_default();
    int i;
    o.label_property = "label";
    sb_printf(&ply, "ply\nformat ascii 1.0\nelement extra 1\nproperty list uchar int l\nelement vertex 4\nproperty float x\nproperty float y\n"
                    "property float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty int label\n"
                    "element face 2\nproperty list uchar int vertex_indices\nend_header\n3 1 2 3\n");
    for (i = 0; i < 4; ++i) sb_printf(&ply, "%d 0 1 0 0 1 %d\n", i, i);
    sb_printf(&ply, "3 0 1 2\n4 0 1 2 3\n");
    sb_printf(&bin, "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
                    "property int label\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n");
    for (i = 0; i < 3; ++i) { sb_ply_value(&bin, 7, i, 2); sb_ply_value(&bin, 7, 1, 2); sb_ply_value(&bin, 7, 2, 2); sb_ply_value(&bin, 4, i, 2); }
    sb_ply_value(&bin, 1, 3, 2); sb_ply_value(&bin, 5, 0, 2); sb_ply_value(&bin, 5, 1, 2); sb_ply_value(&bin, 5, 2, 2);
    sample_las(&las, 4, 7, 2, pts, cls, 0, 2, 2);
    FAULT_INJECT(r, { r = psimp_pointcloud_read_memory(ply.p, ply.n, PSIMP_FORMAT_PLY, &o, &c, NULL);
                      if (r == PSIMP_OK) { CHECK(c.count == 4 && c.labels[3] == 3 && c.normals[2] == 1); }
                      psimp_pointcloud_free(&c); });
    FAULT_INJECT(r, { r = psimp_mesh_read_memory(ply.p, ply.n, PSIMP_FORMAT_PLY, NULL, &m, NULL);
                      if (r == PSIMP_OK) { CHECK(m.face_count == 2 && m.face_offsets[2] == 7); }
                      psimp_mesh_free(&m); });
    FAULT_INJECT(r, { r = psimp_pointcloud_read_memory(bin.p, bin.n, PSIMP_FORMAT_PLY, &o, &c, NULL);
                      if (r == PSIMP_OK) { CHECK(c.count == 3 && c.labels[2] == 2 && c.xyz[6] == 2); }
                      psimp_pointcloud_free(&c); });
    FAULT_INJECT(r, { r = psimp_mesh_read_memory(bin.p, bin.n, PSIMP_FORMAT_PLY, NULL, &m, NULL);
                      if (r == PSIMP_OK) { CHECK(m.face_count == 1); }
                      psimp_mesh_free(&m); });
    FAULT_INJECT(r, { r = psimp_mesh_read_memory(obj, strlen(obj), PSIMP_FORMAT_OBJ, NULL, &m, NULL);
                      if (r == PSIMP_OK) { CHECK(m.face_count == 4 && m.group_count == 3 && m.face_group[3] == 1); }
                      psimp_mesh_free(&m); });
    FAULT_INJECT(r, { r = psimp_pointcloud_read_memory(obj, strlen(obj), PSIMP_FORMAT_OBJ, NULL, &c, NULL);
                      if (r == PSIMP_OK) { CHECK(c.count == 4); }
                      psimp_pointcloud_free(&c); });
    FAULT_INJECT(r, { r = psimp_pointcloud_read_memory(xyz, strlen(xyz), PSIMP_FORMAT_XYZ, NULL, &c, NULL);
                      if (r == PSIMP_OK) { CHECK(c.count == 3 && c.normals); }
                      psimp_pointcloud_free(&c); });
    FAULT_INJECT(r, { r = psimp_pointcloud_read_memory(las.p, las.n, PSIMP_FORMAT_LAS, NULL, &c, NULL);
                      if (r == PSIMP_OK) { CHECK(c.count == 2 && c.classification[1] == 3); }
                      psimp_pointcloud_free(&c); });
    CHECK(write_file(tmp_path("fault.ply"), ply.p, ply.n));
    FAULT_INJECT(r, { r = psimp_pointcloud_load(tmp_path("fault.ply"), &o, &c, NULL);
                      psimp_pointcloud_free(&c); });
    sb_free(&ply);
    sb_free(&bin);
    sb_free(&las);
}

int main(void)
{
    pick_tmp_dir();
    RUN(test_segments_basic);
    RUN(test_segments_errors);
    RUN(test_segments_byte_offsets);
    RUN(test_segments_long_lines_and_exact);
    RUN(test_segments_fault);
    RUN(test_ply_every_type_and_encoding);
    RUN(test_ply_lists_and_extra_elements);
    RUN(test_ply_fast_paths_and_files);
    RUN(test_ply_fixed_rows_labels);
    RUN(test_pointcloud_save_roundtrip);
    RUN(test_ply_face_order_and_degenerate);
    RUN(test_mesh_save_roundtrip);
    RUN(test_obj_forms);
    RUN(test_obj_many_groups);
    RUN(test_xyz);
    RUN(test_las_versions_and_formats);
    RUN(test_las_returns);
    RUN(test_las_units);
    RUN(test_bad_inputs);
    RUN(test_bad_inputs_more);
    RUN(test_files_missing);
    RUN(test_fault_injection);
    return TEST_END();
}
