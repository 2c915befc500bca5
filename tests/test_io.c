/* tests/test_io.c - readers and writers (>>io): segment text, PLY, OBJ, XYZ, LAS.
 * Every file is generated here (under build/test_io_tmp*), nothing is read from ../shared. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdint.h>

#define TMPDIR "build"
static char tmp_path_buf[256];
static const char *tmp_path(const char *name)
{
    snprintf(tmp_path_buf, sizeof(tmp_path_buf), TMPDIR "/test_io_%s", name);
    return tmp_path_buf;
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

int main(void)
{
    RUN(test_segments_basic);
    RUN(test_segments_errors);
    RUN(test_segments_long_lines_and_exact);
    RUN(test_segments_fault);
    return TEST_END();
}
