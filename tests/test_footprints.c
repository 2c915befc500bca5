/* tests/test_footprints.c - GeoJSON building footprints: the strict JSON reader and the GeoJSON
 * on it (>>io), the point and cell tests and outlines (>>classes), and footprints through
 * psimp_reconstruct on generated row houses (examples/psimp_synth.h), down to the CityJSON ids
 * and attributes. Every input is generated here; nothing is read from ../shared. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"

static psimp_result parse(const char *text, psimp_footprints *fp, psimp_diag *d)
{
    return psimp_footprints_parse(text, strlen(text), NULL, fp, d);
}
/* Parses text expecting failure `want`; the output must be zeroed and the message non-empty. */
static void expect_fail(const char *text, psimp_result want, const char *word)
{
    psimp_footprints fp;
    psimp_diag d;
    psimp_result r = parse(text, &fp, &d);
    CHECKM(r == want, "%s: got %d (%s), want %d", text, (int)r, d.message, (int)want);
    CHECK(fp.feature_count == 0 && fp.points == NULL && fp.ids == NULL && fp.text == NULL);
    CHECKM(d.message[0] && (!word || strstr(d.message, word)), "%s: message '%s' lacks '%s'", text, d.message, word ? word : "");
    psimp_footprints_free(&fp);
}

static const char *collection =
    "{\"type\": \"FeatureCollection\", \"crs\": {\"type\": \"name\"},\n"
    " \"features\": [\n"
    "  {\"type\": \"Feature\", \"id\": \"a\\u00e9\\ud83d\\ude00\\n\", \"properties\": {\"h\": 1.5e1, \"big\": 1e400, \"l\": [true, null]},\n"
    "   \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[[0, 0, 7], [10, 0, 7], [10, 0, 7], [10, 10], [0, 10, 7, 8], [0, 0, 7]],\n"
    "                                                      [[2, 2], [2, 4], [4, 4], [4, 2], [2, 2]]]}},\n"
    "  {\"geometry\": {\"type\": \"MultiPolygon\", \"coordinates\":\n"
    "   [[[[10, 0], [20, 0], [20, 10], [10, 10], [10, 0]]], [[[30, 0], [31, 0], [31, 1], [30, 0]]]]}, \"id\": 7, \"type\": \"Feature\", \"properties\": null},\n"
    "  {\"type\": \"Feature\", \"geometry\": {\"type\": \"Polygon\", \"bbox\": [0, 0, 1, 1], \"coordinates\": [[[-1.5e-3, 2E+2], [1, 2], [3, -4.25], [-1.5e-3, 2E+2]]]}},\n"
    "  {\"type\": \"Feature\", \"id\": \"x\", \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}},\n"
    "  {\"type\": \"Feature\", \"id\": \"x\", \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}},\n"
    "  {\"type\": \"Feature\", \"id\": \"x~4\", \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}\n"
    " ]}";

static void test_parse_collection(void)
{
    psimp_footprints fp;
    psimp_diag d;
    size_t f;
    CHECK(parse(collection, &fp, &d) == PSIMP_OK);
    CHECK(fp.feature_count == 6 && fp.polygon_count == 7 && fp.ring_count == 8);
    /* feature 0: outer ring without its repeated closing point and the duplicate (10, 0), a hole */
    CHECK(fp.feature_offsets[1] == 1 && fp.polygon_offsets[1] == 2);
    CHECK(fp.ring_offsets[1] == 4 && fp.ring_offsets[2] == 8);
    CHECK(fp.points[0].x == 0 && fp.points[1].x == 10 && fp.points[2].x == 10 && fp.points[2].y == 10 && fp.points[3].y == 10);
    /* feature 1: a MultiPolygon keeps its two parts */
    CHECK(fp.feature_offsets[2] == 3 && fp.polygon_offsets[3] == 4);
    CHECK(fp.points[fp.ring_offsets[2]].x == 10 && fp.points[fp.ring_offsets[3]].x == 30);
    CHECK(fp.points[fp.ring_offsets[4]].x == -1.5e-3 && fp.points[fp.ring_offsets[4]].y == 200.0);
    CHECK(strcmp(fp.ids[0], "a\xc3\xa9\xf0\x9f\x98\x80\n") == 0 && fp.id_given[0]);
    CHECK(strcmp(fp.ids[1], "7") == 0 && fp.id_given[1]);
    CHECK(strcmp(fp.ids[2], "f2") == 0 && !fp.id_given[2]);
    /* duplicates: the later one renamed, and again while the new name collides with a given id */
    CHECK(strcmp(fp.ids[3], "x") == 0 && strcmp(fp.ids[5], "x~4") == 0 && strcmp(fp.ids[4], "x~4~4") == 0);
    CHECK(fp.properties[0] && strcmp(fp.properties[0], "{\"h\": 1.5e1, \"big\": 1e400, \"l\": [true, null]}") == 0);
    CHECK(fp.properties[1] == NULL && fp.properties[2] == NULL);
    for (f = 0; f < fp.feature_count; ++f) {
        size_t g;
        for (g = 0; g < f; ++g) CHECK(strcmp(fp.ids[f], fp.ids[g]) != 0);
    }
    psimp_footprints_free(&fp);
    psimp_footprints_free(&fp);
    CHECK(fp.feature_count == 0 && fp.points == NULL);
}

static void test_parse_forms(void)
{
    psimp_footprints fp;
    psimp_diag d;
    CHECK(parse("{\"type\":\"Feature\",\"id\":\"a\",\"properties\":{},\"geometry\":{\"type\":\"Polygon\","
                "\"coordinates\":[[[0,0],[1,0],[0,1],[0,0]]]}}", &fp, &d) == PSIMP_OK);
    CHECK(fp.feature_count == 1 && strcmp(fp.ids[0], "a") == 0 && strcmp(fp.properties[0], "{}") == 0 && fp.point_count == 3);
    psimp_footprints_free(&fp);
    CHECK(parse(" \r\n\t{\"coordinates\":[[[0,0],[1,0],[1,1],[0,0]]],\"type\":\"MultiPolygon\"} ", &fp, &d) ==
          PSIMP_ERR_PARSE); /* MultiPolygon coordinates one level too shallow */
    CHECK(parse("{\"coordinates\":[[[0,0],[1,0],[1,1],[0,0]]],\"type\":\"Polygon\"}", &fp, &d) == PSIMP_OK);
    CHECK(fp.feature_count == 1 && strcmp(fp.ids[0], "f0") == 0 && !fp.id_given[0] && fp.properties[0] == NULL);
    psimp_footprints_free(&fp);
    CHECK(parse("{\"type\":\"FeatureCollection\",\"features\":[]}", &fp, &d) == PSIMP_OK && fp.feature_count == 0);
    CHECK(fp.feature_offsets && fp.feature_offsets[0] == 0);
    psimp_footprints_free(&fp);
    CHECK(psimp_footprints_parse(NULL, 0, NULL, &fp, &d) == PSIMP_ERR_PARSE);
    CHECK(psimp_footprints_parse(NULL, 3, NULL, &fp, &d) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_footprints_parse("{}", 2, NULL, NULL, &d) == PSIMP_ERR_INVALID_ARGUMENT);
    /* the text need not be NUL-terminated: a longer buffer, cut */
    CHECK(psimp_footprints_parse("{\"type\":\"Polygon\",\"coordinates\":[[[0,0],[1,0],[1,1],[0,0]]]}xyz", 60, NULL, &fp, &d) ==
          PSIMP_OK);
    psimp_footprints_free(&fp);
}

static void test_parse_errors(void)
{
    psimp_footprints fp;
    psimp_diag d;
    char deep[400];
    int k, n;
    /* line and byte of a malformed file */
    CHECK(parse("{\"type\": \"FeatureCollection\",\n \"features\": [\n  ,]}", &fp, &d) == PSIMP_ERR_PARSE);
    CHECKM(d.line == 3 && d.byte_offset == 47 && strstr(d.message, "line 3, byte 47"), "line %zu byte %zu: %s", d.line,
           d.byte_offset, d.message);
    CHECK(parse("{\"type\": \"FeatureCollection\", \"features\": [\n{\"type\":\"Feature\",\"geometry\":null},]}", &fp, &d) ==
          PSIMP_ERR_PARSE);
    CHECKM(d.line == 2 && strstr(d.message, "trailing comma"), "%s", d.message);
    expect_fail("", PSIMP_ERR_PARSE, "end of input");
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 0]]]} x", PSIMP_ERR_PARSE, "after");
    expect_fail("[1, 2]", PSIMP_ERR_PARSE, "top level");
    expect_fail("{\"type\": 3}", PSIMP_ERR_PARSE, "type");
    expect_fail("{'type': 'Polygon'}", PSIMP_ERR_PARSE, "member name");
    expect_fail("{\"type\" \"Polygon\"}", PSIMP_ERR_PARSE, "':'");
    expect_fail("{\"type\": \"Polygon\" /* c */}", PSIMP_ERR_PARSE, "line 1");
    expect_fail("\xef\xbb\xbf{}", PSIMP_ERR_PARSE, "byte order mark");
    /* duplicate member names */
    expect_fail("{\"type\": \"Polygon\", \"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}",
                PSIMP_ERR_PARSE, "duplicate");
    expect_fail("{\"type\": \"Feature\", \"properties\": {\"a\": 1, \"b\": 2, \"a\": 3}, \"geometry\": {\"type\": \"Polygon\", "
                "\"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}", PSIMP_ERR_PARSE, "duplicate");
    /* numbers */
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": [[[1e400, 0], [1, 0], [1, 1], [1e400, 0]]]}", PSIMP_ERR_NONFINITE, "range");
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": [[[-1e999, 0], [1, 0], [1, 1], [0, 0]]]}", PSIMP_ERR_NONFINITE, NULL);
    {
        static const char *const bad[] = {"01", "1.", ".5", "+1", "-", "1e", "1e+", "0x10", "NaN", "Infinity", "-.5", "1.e3"};
        size_t b;
        for (b = 0; b < sizeof bad / sizeof bad[0]; ++b) {
            char t[160];
            snprintf(t, sizeof t, "{\"type\": \"Polygon\", \"coordinates\": [[[%s, 0], [1, 0], [1, 1], [0, 0]]]}", bad[b]);
            expect_fail(t, PSIMP_ERR_PARSE, "line 1");
        }
    }
    CHECK(parse("{\"type\": \"Polygon\", \"coordinates\": [[[-0.0, 1E2], [0.5e-3, 0], [1e-400, 1], [-0, 1e2]]]}", &fp, &d) ==
          PSIMP_OK);
    CHECK(fp.point_count == 3 && fp.points[0].y == 100.0 && fp.points[1].x == 0.0005);
    psimp_footprints_free(&fp);
    /* strings: escapes and UTF-8 */
    expect_fail("{\"type\": \"Feature\", \"id\": \"\\ud800\", \"geometry\": null}", PSIMP_ERR_PARSE, "surrogate");
    expect_fail("{\"type\": \"Feature\", \"id\": \"\\udc00x\", \"geometry\": null}", PSIMP_ERR_PARSE, "surrogate");
    expect_fail("{\"type\": \"Feature\", \"id\": \"\\u12g4\", \"geometry\": null}", PSIMP_ERR_PARSE, "escape");
    expect_fail("{\"type\": \"Feature\", \"id\": \"\\x\", \"geometry\": null}", PSIMP_ERR_PARSE, "escape");
    expect_fail("{\"type\": \"Feature\", \"id\": \"a\tb\", \"geometry\": null}", PSIMP_ERR_PARSE, "control");
    expect_fail("{\"type\": \"Feature\", \"id\": \"\xff\", \"geometry\": null}", PSIMP_ERR_PARSE, "UTF-8");
    expect_fail("{\"type\": \"Feature\", \"id\": \"\xc0\xaf\", \"geometry\": null}", PSIMP_ERR_PARSE, "UTF-8");
    expect_fail("{\"type\": \"Feature\", \"id\": \"\xed\xa0\x80\", \"geometry\": null}", PSIMP_ERR_PARSE, "UTF-8");
    expect_fail("{\"type\": \"Feature\", \"id\": \"\xe2\x82\", \"geometry\": null}", PSIMP_ERR_PARSE, "UTF-8");
    expect_fail("{\"type\": \"Feature\", \"id\": \"abc", PSIMP_ERR_PARSE, "unterminated");
    expect_fail("{\"type\": \"Feature\", \"id\": \"a\\u0000b\", \"geometry\": {\"type\": \"Polygon\", \"coordinates\": "
                "[[[0, 0], [1, 0], [1, 1], [0, 0]]]}}", PSIMP_ERR_PARSE, "NUL");
    /* GeoJSON */
    expect_fail("{\"type\": \"Point\", \"coordinates\": [1, 2]}", PSIMP_ERR_UNSUPPORTED, "Point");
    expect_fail("{\"type\": \"FeatureCollection\", \"features\": [{\"type\": \"Feature\", \"geometry\": {\"type\": "
                "\"GeometryCollection\", \"geometries\": []}}]}", PSIMP_ERR_UNSUPPORTED, "GeometryCollection");
    expect_fail("{\"type\": \"Feature\", \"geometry\": null}", PSIMP_ERR_PARSE, "without geometry");
    expect_fail("{\"type\": \"Feature\", \"id\": [1], \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}",
                PSIMP_ERR_PARSE, "id");
    expect_fail("{\"type\": \"Feature\", \"properties\": 3, \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}",
                PSIMP_ERR_PARSE, "properties");
    expect_fail("{\"type\": \"FeatureCollection\", \"features\": [3]}", PSIMP_ERR_PARSE, "not a Feature");
    expect_fail("{\"type\": \"FeatureCollection\"}", PSIMP_ERR_PARSE, "features");
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 1], [0, 1]]]}", PSIMP_ERR_PARSE, "not closed");
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [0, 0]]]}", PSIMP_ERR_PARSE, "at least 4");
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, 0], [1, 0], [0, 0]]]}", PSIMP_ERR_PARSE, "distinct");
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1], [1, 1], [0, 0]]]}", PSIMP_ERR_PARSE, "position");
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": [[[0, 0], [1, \"2\"], [1, 1], [0, 0]]]}", PSIMP_ERR_PARSE, "position");
    expect_fail("{\"type\": \"Polygon\", \"coordinates\": []}", PSIMP_ERR_PARSE, "polygon");
    expect_fail("{\"type\": \"MultiPolygon\", \"coordinates\": []}", PSIMP_ERR_PARSE, "MultiPolygon");
    expect_fail("{\"type\": \"Polygon\"}", PSIMP_ERR_PARSE, "coordinates");
    /* nesting: PSIMP_JSON_MAX_DEPTH containers in all is fine, one more is an error */
    for (k = 0; k < 2; ++k) {
        int depth = PSIMP_JSON_MAX_DEPTH - 2 + k, i; /* inside the root object and its properties object */
        n = snprintf(deep, sizeof deep, "{\"type\":\"Feature\",\"properties\":{\"a\":");
        for (i = 0; i < depth; ++i) deep[n++] = '[';
        for (i = 0; i < depth; ++i) deep[n++] = ']';
        n += snprintf(deep + n, sizeof deep - (size_t)n, "},\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[[0,0],[1,0],[1,1],[0,0]]]}}");
        if (k == 0) { CHECK(parse(deep, &fp, &d) == PSIMP_OK); psimp_footprints_free(&fp); }
        else expect_fail(deep, PSIMP_ERR_PARSE, "nesting");
    }
    memset(deep, '[', 300);
    deep[300] = '\0';
    expect_fail(deep, PSIMP_ERR_PARSE, "nesting");
}

/* Every proper prefix of a valid file is an error, never a crash, and leaves nothing allocated. */
static void test_truncated(void)
{
    size_t n = strlen(collection), k;
    psimp_footprints fp;
    psimp_diag d;
    int bad = 0;
    for (k = 0; k < n; ++k) {
        psimp_result r = psimp_footprints_parse(collection, k, NULL, &fp, &d);
        if (r != PSIMP_ERR_PARSE || fp.feature_count || fp.text || d.byte_offset > k) bad++;
    }
    CHECKM(bad == 0, "%d prefixes not rejected cleanly", bad);
}

static void test_load(void)
{
    const char *path = "build/test_footprints.geojson";
    FILE *f = fopen(path, "wb");
    psimp_footprints a, b;
    psimp_diag d;
    if (!f) { path = "/tmp/test_footprints.geojson"; f = fopen(path, "wb"); }
    CHECK(f != NULL);
    if (!f) return;
    fputs(collection, f);
    fclose(f);
    CHECK(psimp_footprints_load(path, NULL, &a, &d) == PSIMP_OK);
    CHECK(parse(collection, &b, &d) == PSIMP_OK);
    CHECK(a.point_count == b.point_count && a.text_size == b.text_size && memcmp(a.text, b.text, a.text_size) == 0);
    CHECK(memcmp(a.points, b.points, a.point_count * sizeof(psimp_vec2)) == 0);
    psimp_footprints_free(&a);
    psimp_footprints_free(&b);
    remove(path);
    CHECK(psimp_footprints_load("build/no_such_file.geojson", NULL, &a, &d) == PSIMP_ERR_IO && a.points == NULL);
}

static void test_parse_allocation_failures(void)
{
    psimp_footprints fp;
    psimp_diag d;
    psimp_result r = PSIMP_OK;
    FAULT_INJECT(r, { r = parse(collection, &fp, &d);
                      if (r == PSIMP_OK) psimp_footprints_free(&fp);
                      else CHECK(fp.points == NULL && fp.ids == NULL && fp.text == NULL && fp.feature_count == 0); });
}

/* Two unit squares side by side (ids "left", "right"); the left one with a hole. */
static const char *two_squares =
    "{\"type\":\"FeatureCollection\",\"features\":["
    "{\"type\":\"Feature\",\"id\":\"left\",\"geometry\":{\"type\":\"Polygon\",\"coordinates\":"
    "[[[0,0],[1,0],[1,1],[0,1],[0,0]],[[0.25,0.25],[0.25,0.75],[0.75,0.75],[0.75,0.25],[0.25,0.25]]]}},"
    "{\"type\":\"Feature\",\"id\":\"right\",\"geometry\":{\"type\":\"Polygon\",\"coordinates\":"
    "[[[1,0],[2,0],[2,1],[1,1],[1,0]]]}}]}";

static void test_locate_segments(void)
{
    psimp_footprints fp;
    psimp_diag d;
    psimp_segment2 *seg = NULL;
    size_t n = 0, i, k;
    CHECK(parse(two_squares, &fp, &d) == PSIMP_OK);
    CHECK(psimp_footprints_locate(&fp, 0.1, 0.5) == 0);
    CHECK(psimp_footprints_locate(&fp, 0.5, 0.5) == PSIMP_NONE); /* in the hole */
    CHECK(psimp_footprints_locate(&fp, 1.5, 0.5) == 1);
    CHECK(psimp_footprints_locate(&fp, 2.5, 0.5) == PSIMP_NONE);
    CHECK(psimp_footprints_locate(NULL, 0.1, 0.5) == PSIMP_NONE);
    /* 4 + 4 outer sides and 4 hole sides, the shared side once */
    CHECK(psimp_footprints_segments(&fp, NULL, &seg, &n) == PSIMP_OK && n == 11);
    for (i = 0, k = 0; i < n; ++i) /* the shared side as the left square has it (first in file order) */
        if (seg[i].x0 == 1 && seg[i].x1 == 1) { k++; CHECK(seg[i].y0 == 0 && seg[i].y1 == 1); }
    CHECK(k == 1);
    psimp_segments_free_array(NULL, seg, n);
    psimp_footprints_free(&fp);
}

/* The grid that psimp_footprints_apply and the lift use finds what the plain scan finds: many
 * small squares, one large footprint over them (the first in file order wins), flat ones. */
static void test_grid_locate(void)
{
    char *gj = (char *)malloc(200000);
    size_t n = 0, k, bad = 0;
    int i, j;
    psimp_footprints fp;
    psimp_diag d;
    psimp__fp_grid G;
    if (!gj) return;
    n += (size_t)snprintf(gj + n, 200000 - n, "{\"type\":\"FeatureCollection\",\"features\":[");
    for (j = 0; j < 30; ++j)
        for (i = 0; i < 30; ++i)
            n += (size_t)snprintf(gj + n, 200000 - n, "{\"type\":\"Feature\",\"geometry\":{\"type\":\"Polygon\",\"coordinates\":"
                                  "[[[%d,%d],[%d.8,%d],[%d.8,%d.8],[%d,%d.8],[%d,%d]]]}},", i, j, i, j, i, j, i, j, i, j);
    n += (size_t)snprintf(gj + n, 200000 - n, "{\"type\":\"Feature\",\"geometry\":{\"type\":\"Polygon\",\"coordinates\":"
                          "[[[5,5],[25.5,5],[25.5,25.5],[5,5]]]}},");
    n += (size_t)snprintf(gj + n, 200000 - n, "{\"type\":\"Feature\",\"geometry\":{\"type\":\"Polygon\",\"coordinates\":"
                          "[[[-3,40],[-2,40],[-1,40],[-3,40]]]}}]}");
    CHECK(parse(gj, &fp, &d) == PSIMP_OK && fp.feature_count == 902);
    CHECK(psimp__fp_grid_build(&G, &fp, NULL) == PSIMP_OK && G.g > 1);
    test_seed(5);
    for (k = 0; k < 20000; ++k) {
        double x = test_range(-5.0, 35.0), y = test_range(-5.0, 45.0);
        if (k % 7 == 0) { x = floor(x) + 0.8; } /* on square sides */
        if (psimp__fp_grid_locate(&G, x, y) != psimp_footprints_locate(&fp, x, y)) bad++;
    }
    CHECKM(bad == 0, "%zu points located differently", bad);
    CHECK(psimp__fp_grid_locate(&G, 10.9, 6.5) == 900); /* in the triangle, outside every square */
    CHECK(psimp__fp_grid_locate(&G, 10.5, 6.4) == 6 * 30 + 10); /* a square first in file order */
    psimp__fp_grid_free(&G);
    psimp_footprints_free(&fp);
    free(gj);
}

/* Footprints of the generated scene: one per unit of each row, the rectangle of the unit. */
static void scene_geojson(const synth_city *s, double dx, double dy, char *buf, size_t cap)
{
    size_t u, n = 0;
    n += (size_t)snprintf(buf + n, cap - n, "{\"type\":\"FeatureCollection\",\"features\":[");
    for (u = 0; u < s->unit_count; ++u) {
        const synth_unit *U = &s->units[u];
        const synth_city_building *B = &s->buildings[U->building];
        double cu[5] = {0, 1, 1, 0, 0}, cv[5] = {0, 0, 1, 1, 0};
        int i;
        n += (size_t)snprintf(buf + n, cap - n, "%s{\"type\":\"Feature\",\"id\":\"unit %lu\",\"properties\":{\"unit\":%lu,"
                              "\"name\":\"h\\u00e4us\"},\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[",
                              u ? "," : "", (unsigned long)u, (unsigned long)u);
        for (i = 0; i < 5; ++i) {
            double x, y;
            synth_city_to_world(B, U->ox + cu[i] * U->sx, U->oy + cv[i] * U->sy, &x, &y);
            n += (size_t)snprintf(buf + n, cap - n, "%s[%.17g,%.17g]", i ? "," : "", x + dx, y + dy);
        }
        n += (size_t)snprintf(buf + n, cap - n, "]]}}");
    }
    snprintf(buf + n, cap - n, "]}");
}

typedef struct membuf { char *p; size_t n, cap; } membuf;
static int membuf_write(void *user, const void *data, size_t size)
{
    membuf *b = (membuf *)user;
    if (b->n + size + 1 > b->cap) {
        size_t c = (b->n + size + 1) * 2;
        char *q = (char *)realloc(b->p, c);
        if (!q) return 1;
        b->p = q;
        b->cap = c;
    }
    memcpy(b->p + b->n, data, size);
    b->n += size;
    b->p[b->n] = '\0';
    return 0;
}

/* Two attached houses: without footprints one building (a connected roof), with the two
 * footprints exactly two valid solids, each under its feature id and properties in CityJSON. */
static void test_row_houses(void)
{
    synth_city_options so = synth_city_options_default();
    synth_city s;
    psimp_pointcloud c;
    psimp_footprints fp;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh m, m2;
    psimp_diag d;
    psimp_cityjson_options co = psimp_cityjson_options_default();
    membuf out = {NULL, 0, 0};
    char gj[4096];
    psimp_result r;
    so.seed = 71;
    so.size_x = so.size_y = 40.0;
    so.houses = 0; so.rows = 1; so.row_units = 2;
    so.trees = so.trees_touching = so.hedges = so.cars = so.occlusions = 0;
    so.slope = 0.02; so.undulation = 0.0;
    so.offset_x = 85000.0; so.offset_y = 447000.0;
    CHECK(synth_city_make(&so, &s) == 0);
    CHECK(s.unit_count == 2 && s.building_count == 1);
    c = synth_city_cloud(&s);
    c.labels = NULL;
    r = psimp_reconstruct(&c, &o, &m, &rep);
    CHECK(r == PSIMP_OK);
    printf("metric footprints=none buildings=%zu valid=%zu faces=%zu\n", rep.lift.buildings, rep.lift.valid_solids, m.face_count);
    psimp_mesh_free(&m);
    scene_geojson(&s, 0.0, 0.0, gj, sizeof gj);
    CHECK(parse(gj, &fp, &d) == PSIMP_OK && fp.feature_count == 2);
    o.footprints = &fp;
    r = psimp_reconstruct(&c, &o, &m, &rep);
    CHECKM(r == PSIMP_OK, "%s at %s: %s", psimp_result_string(r), rep.failed_stage ? rep.failed_stage : "-", rep.diag.message);
    printf("metric footprints=2 buildings=%zu valid=%zu faces=%zu\n", rep.lift.buildings, rep.lift.valid_solids, m.face_count);
    CHECK(rep.lift.buildings == 2 && rep.lift.valid_solids == 2);
    if (r == PSIMP_OK) {
        size_t f, roof[2] = {0, 0};
        for (f = 0; f < m.face_count; ++f) {
            const psimp_mesh_group *g = &m.groups[m.face_group[f]];
            CHECK(g->building == PSIMP_NONE || g->building < 2);
            if (g->building != PSIMP_NONE && g->kind == PSIMP_SURFACE_ROOF) roof[g->building]++;
        }
        CHECK(roof[0] > 0 && roof[1] > 0);
        co.building_info_count = fp.feature_count;
        co.building_names = fp.ids;
        co.building_attributes = fp.properties;
        CHECK(psimp_cityjson_write(&m, &co, membuf_write, &out) == PSIMP_OK);
        CHECK(out.p && strstr(out.p, "\"unit 0\":{\"type\":\"Building\",\"attributes\":{\"unit\":0,\"name\":\"h\\u00e4us\"},"));
        CHECK(out.p && strstr(out.p, "\"unit 1\":{\"type\":\"Building\",\"attributes\":{\"unit\":1,"));
        CHECK(out.p && !strstr(out.p, "building_") && !strstr(out.p, "MultiSurface"));
        CHECK(out.p && psimp__json_is_object(out.p, NULL) == PSIMP_OK);
        /* attributes that are not one JSON object are refused before anything is written */
        {
            const char *bad[2] = {"{\"a\":1}", "{\"a\":1} x"};
            membuf none = {NULL, 0, 0};
            co.building_attributes = bad;
            CHECK(psimp_cityjson_write(&m, &co, membuf_write, &none) == PSIMP_ERR_INVALID_ARGUMENT && none.n == 0);
            free(none.p);
        }
        /* same input, same output */
        CHECK(psimp_reconstruct(&c, &o, &m2, NULL) == PSIMP_OK);
        CHECK(m2.vertex_count == m.vertex_count && m2.face_count == m.face_count &&
              memcmp(m2.positions, m.positions, 3 * m.vertex_count * sizeof(double)) == 0);
        psimp_mesh_free(&m2);
        psimp_mesh_free(&m);
    }
    free(out.p);
    psimp_footprints_free(&fp);
    /* footprints far from the points (another coordinate system): an error naming the problem */
    scene_geojson(&s, -85000.0, -447000.0, gj, sizeof gj);
    CHECK(parse(gj, &fp, &d) == PSIMP_OK);
    o.footprints = &fp;
    r = psimp_reconstruct(&c, &o, &m, &rep);
    CHECK(r == PSIMP_ERR_INVALID_ARGUMENT && rep.failed_stage && strcmp(rep.failed_stage, "footprints") == 0);
    CHECKM(strstr(rep.diag.message, "none of the 2 footprints") && strstr(rep.diag.message, "coordinate system"), "%s",
           rep.diag.message);
    CHECK(m.face_count == 0 && m.positions == NULL);
    psimp_footprints_free(&fp);
    /* one footprint right, one shifted away: that one is named */
    {
        char gj2[4096];
        const char *second;
        scene_geojson(&s, 0.0, 0.0, gj, sizeof gj);
        scene_geojson(&s, 0.0, 500.0, gj2, sizeof gj2);
        second = strstr(gj2, ",{\"type\":\"Feature\",\"id\":\"unit 1\"");
        CHECK(second != NULL);
        if (second) {
            char *cut = strstr(gj, ",{\"type\":\"Feature\",\"id\":\"unit 1\"");
            if (cut) strcpy(cut, second);
        }
        CHECK(parse(gj, &fp, &d) == PSIMP_OK && fp.feature_count == 2);
        r = psimp_reconstruct(&c, &o, &m, &rep);
        CHECK(r == PSIMP_ERR_INVALID_ARGUMENT);
        CHECKM(strstr(rep.diag.message, "footprint 1 (id 'unit 1')"), "%s", rep.diag.message);
        psimp_footprints_free(&fp);
    }
    /* footprints need the roles */
    CHECK(parse(two_squares, &fp, &d) == PSIMP_OK);
    o.no_roles = 1;
    CHECK(psimp_reconstruct(&c, &o, &m, &rep) == PSIMP_ERR_INVALID_ARGUMENT);
    psimp_footprints_free(&fp);
    synth_city_free(&s);
}

/* Two detached houses under one MultiPolygon feature: one building of two shells, valid, and a
 * MultiSolid in CityJSON. */
static void test_multipolygon_building(void)
{
    synth_city_options so = synth_city_options_default();
    synth_city s;
    psimp_pointcloud c;
    psimp_footprints fp;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh m;
    psimp_diag d;
    psimp_cityjson_options co = psimp_cityjson_options_default();
    membuf out = {NULL, 0, 0};
    char gj[4096];
    size_t n = 0, b;
    psimp_result r;
    so.seed = 72;
    so.size_x = so.size_y = 60.0;
    so.houses = 2; so.rows = 0;
    so.trees = so.trees_touching = so.hedges = so.cars = so.occlusions = 0;
    so.slope = 0.0; so.undulation = 0.0;
    CHECK(synth_city_make(&so, &s) == 0);
    CHECK(s.building_count == 2);
    c = synth_city_cloud(&s);
    c.labels = NULL;
    n += (size_t)snprintf(gj + n, sizeof gj - n, "{\"type\":\"Feature\",\"id\":\"pair\",\"geometry\":{\"type\":\"MultiPolygon\",\"coordinates\":[");
    for (b = 0; b < s.building_count && b < 2; ++b) {
        int i;
        n += (size_t)snprintf(gj + n, sizeof gj - n, "%s[[", b ? "," : "");
        for (i = 0; i <= 4; ++i)
            n += (size_t)snprintf(gj + n, sizeof gj - n, "%s[%.17g,%.17g]", i ? "," : "", s.buildings[b].poly[i % 4][0],
                                  s.buildings[b].poly[i % 4][1]);
        n += (size_t)snprintf(gj + n, sizeof gj - n, "]]");
    }
    snprintf(gj + n, sizeof gj - n, "]}}");
    CHECK(parse(gj, &fp, &d) == PSIMP_OK && fp.feature_count == 1 && fp.polygon_count == 2);
    o.footprints = &fp;
    r = psimp_reconstruct(&c, &o, &m, &rep);
    CHECKM(r == PSIMP_OK, "%s: %s", psimp_result_string(r), rep.diag.message);
    printf("metric multipolygon buildings=%zu valid=%zu\n", rep.lift.buildings, rep.lift.valid_solids);
    CHECK(rep.lift.buildings == 1 && rep.lift.valid_solids == 1);
    if (r == PSIMP_OK) {
        co.building_info_count = 1;
        co.building_names = fp.ids;
        CHECK(psimp_cityjson_write(&m, &co, membuf_write, &out) == PSIMP_OK);
        CHECK(out.p && strstr(out.p, "\"pair\":{\"type\":\"Building\",\"geometry\":[{\"type\":\"MultiSolid\",\"lod\":\"2.2\",\"boundaries\":[[[[["));
        CHECK(out.p && strstr(out.p, "\"values\":[[[") && !strstr(out.p, "\"Solid\""));
        CHECK(out.p && psimp__json_is_object(out.p, NULL) == PSIMP_OK); /* well-formed JSON */
        psimp_mesh_free(&m);
    }
    free(out.p);
    psimp_footprints_free(&fp);
    synth_city_free(&s);
}

/* Every allocation failure of the whole pipeline with footprints on a small tile. */
static void test_pipeline_allocation_failures(void)
{
    synth_city_options so = synth_city_options_default();
    synth_city s;
    psimp_pointcloud c;
    psimp_footprints fp;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_mesh m;
    psimp_diag d;
    char gj[4096];
    psimp_result r = PSIMP_OK;
    so.seed = 73;
    so.size_x = so.size_y = 30.0;
    so.density = 3.0;
    so.houses = 0; so.rows = 1; so.row_units = 2;
    so.trees = so.trees_touching = so.hedges = so.cars = so.occlusions = 0;
    CHECK(synth_city_make(&so, &s) == 0);
    c = synth_city_cloud(&s);
    c.labels = NULL;
    scene_geojson(&s, 0.0, 0.0, gj, sizeof gj);
    CHECK(parse(gj, &fp, &d) == PSIMP_OK);
    o.footprints = &fp;
    FAULT_INJECT(r, { r = psimp_reconstruct(&c, &o, &m, NULL);
                      if (r == PSIMP_OK) { CHECK(m.face_count > 0); psimp_mesh_free(&m); }
                      else CHECK(m.face_count == 0 && m.positions == NULL); });
    psimp_footprints_free(&fp);
    synth_city_free(&s);
}

/* Every allocation failure of applying footprints and of their outlines. */
static void test_apply_allocation_failures(void)
{
    psimp_footprints fp;
    psimp_pointcloud c;
    psimp_point_roles roles;
    psimp_diag d;
    double xyz[12] = {0.1, 0.5, 1, 1.5, 0.5, 1, 0.5, 0.5, 1, 3, 3, 1};
    uint8_t role[4] = {PSIMP_ROLE_BUILDING, PSIMP_ROLE_GROUND, PSIMP_ROLE_BUILDING, PSIMP_ROLE_BUILDING};
    psimp_segment2 *seg = NULL;
    size_t n = 0;
    psimp_result r = PSIMP_OK;
    CHECK(parse(two_squares, &fp, &d) == PSIMP_OK);
    memset(&c, 0, sizeof c);
    c.count = 4;
    c.xyz = xyz;
    memset(&roles, 0, sizeof roles);
    roles.count = 4;
    roles.role = role;
    roles.building = 3;
    roles.ground = 1;
    FAULT_INJECT(r, { r = psimp_footprints_apply(&fp, &c, &roles, &d); });
    /* the points in the hole and outside left the buildings */
    CHECK(role[0] == PSIMP_ROLE_BUILDING && role[1] == PSIMP_ROLE_GROUND && role[2] == PSIMP_ROLE_OTHER && role[3] == PSIMP_ROLE_OTHER);
    CHECK(roles.building == 1 && roles.other == 2);
    FAULT_INJECT(r, { r = psimp_footprints_segments(&fp, NULL, &seg, &n);
                      if (r == PSIMP_OK) psimp_segments_free_array(NULL, seg, n);
                      else CHECK(seg == NULL && n == 0); });
    psimp_footprints_free(&fp);
}

int main(void)
{
    RUN(test_parse_collection);
    RUN(test_parse_forms);
    RUN(test_parse_errors);
    RUN(test_truncated);
    RUN(test_load);
    RUN(test_parse_allocation_failures);
    RUN(test_locate_segments);
    RUN(test_grid_locate);
    RUN(test_apply_allocation_failures);
    RUN(test_row_houses);
    RUN(test_multipolygon_building);
    RUN(test_pipeline_allocation_failures);
    return TEST_END();
}
