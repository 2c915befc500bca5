/* test_tiles: >>tiles. A building's feature line does not depend on the tiling (two tilings of
 * a generated town, different sizes and origins, and a shuffled point order); every building is
 * written by exactly one tile; a building across a tile border; a too small overlap is counted
 * in report->cut; a tile with no building; the CityJSONSeq lines parse; allocation failures. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"

/* The feature lines of a tiling, collected through the write callback. */
typedef struct lines {
    char *text;
    size_t n, cap;
    int fail_after; /* > 0: the callback fails on that call */
    int calls;
} lines;
static int lines_write(void *user, const void *data, size_t size)
{
    lines *l = (lines *)user;
    l->calls++;
    if (l->fail_after > 0 && l->calls >= l->fail_after) return 1;
    if (l->n + size + 1 > l->cap) {
        size_t cap = (l->n + size + 1) * 2;
        char *t = (char *)realloc(l->text, cap);
        if (!t) return 1;
        l->text = t;
        l->cap = cap;
    }
    memcpy(l->text + l->n, data, size);
    l->n += size;
    l->text[l->n] = '\0';
    return 0;
}
static void lines_free(lines *l) { free(l->text); memset(l, 0, sizeof *l); }

/* The feature lines of `text`, split (in place) and sorted by id; returns their count. */
static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }
static size_t split_lines(char *text, char **out, size_t cap)
{
    size_t n = 0;
    char *p = text;
    while (p && *p) {
        char *e = strchr(p, '\n');
        if (!e) break;
        *e = '\0';
        if (n < cap) out[n] = p;
        n++;
        p = e + 1;
    }
    if (n <= cap) qsort(out, n, sizeof *out, cmp_str);
    return n;
}

/* The id of a feature line ("{\"type\":\"CityJSONFeature\",\"id\":\"ID\"..."), copied to id. */
static int line_id(const char *line, char *id, size_t cap)
{
    const char *head = "{\"type\":\"CityJSONFeature\",\"id\":\"", *e;
    size_t n = strlen(head);
    if (strncmp(line, head, n) != 0) return 0;
    e = strchr(line + n, '"');
    if (!e || (size_t)(e - line - (long)n) >= cap) return 0;
    memcpy(id, line + n, (size_t)(e - line) - n);
    id[(size_t)(e - line) - n] = '\0';
    return 1;
}

/* Runs every tile of a grid of `size` m with origin (ox, oy) over the cloud's extent. */
static int run_tiling(const psimp_pointcloud *c, double ox, double oy, double size, const psimp_tile_options *o,
                      lines *out, size_t *cut, size_t *tiles)
{
    double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
    size_t i;
    long ix, iy, ix0, iy0, ix1, iy1;
    *cut = 0;
    *tiles = 0;
    for (i = 0; i < c->count; ++i) {
        int k;
        for (k = 0; k < 2; ++k) {
            if (c->xyz[3 * i + k] < lo[k]) lo[k] = c->xyz[3 * i + k];
            if (c->xyz[3 * i + k] > hi[k]) hi[k] = c->xyz[3 * i + k];
        }
    }
    ix0 = (long)floor((lo[0] - ox) / size); ix1 = (long)floor((hi[0] - ox) / size);
    iy0 = (long)floor((lo[1] - oy) / size); iy1 = (long)floor((hi[1] - oy) / size);
    for (iy = iy0; iy <= iy1; ++iy)
        for (ix = ix0; ix <= ix1; ++ix) {
            psimp_tile_report rep;
            psimp_result r = psimp_tile_reconstruct(c, ox + (double)ix * size, oy + (double)iy * size,
                                                    ox + (double)(ix + 1) * size, oy + (double)(iy + 1) * size, o,
                                                    lines_write, out, &rep);
            if (r != PSIMP_OK) { fprintf(stderr, "  tile %ld %ld: %s (%s)\n", ix, iy, psimp_result_string(r), rep.diag.message); return 0; }
            *cut += rep.cut;
            (*tiles)++;
        }
    return 1;
}

/* A copy of c with its points in a random order. */
static psimp_pointcloud shuffle_cloud(const psimp_pointcloud *c)
{
    psimp_pointcloud s;
    size_t i, *perm = (size_t *)malloc(c->count * sizeof *perm);
    memset(&s, 0, sizeof s);
    s.count = c->count;
    s.xyz = (double *)malloc(3 * c->count * sizeof(double));
    s.classification = c->classification ? (uint8_t *)malloc(c->count) : NULL;
    s.returns = c->returns ? (uint8_t *)malloc(c->count) : NULL;
    if (!perm || !s.xyz || (c->classification && !s.classification) || (c->returns && !s.returns)) {
        free(perm); free(s.xyz); free(s.classification); free(s.returns);
        memset(&s, 0, sizeof s);
        return s;
    }
    for (i = 0; i < c->count; ++i) perm[i] = i;
    test_seed(99);
    for (i = c->count; i > 1; --i) {
        size_t j = (size_t)(test_uniform() * (double)i), t = perm[i - 1];
        perm[i - 1] = perm[j];
        perm[j] = t;
    }
    for (i = 0; i < c->count; ++i) {
        memcpy(s.xyz + 3 * i, c->xyz + 3 * perm[i], 3 * sizeof(double));
        if (s.classification) s.classification[i] = c->classification[perm[i]];
        if (s.returns) s.returns[i] = c->returns[perm[i]];
    }
    free(perm);
    return s;
}
static void free_shuffled(psimp_pointcloud *s)
{
    free(s->xyz); free(s->classification); free(s->returns);
    memset(s, 0, sizeof *s);
}

static synth_city town;
static psimp_pointcloud town_cloud;

static void make_town(void)
{
    if (town.point_count) return;
    CHECK(synth_city_make_scene(SYNTH_SCENE_TOWN, 7, 6.0, &town) == 0);
    town_cloud = synth_city_cloud(&town);
    town_cloud.labels = NULL;
}

static psimp_tile_options town_options(void)
{
    psimp_tile_options o = psimp_tile_options_default();
    o.max_building_size = 70.0;
    o.translate[0] = floor(town.bounds[0]);
    o.translate[1] = floor(town.bounds[1]);
    o.reconstruct.no_simplify = 1;
    return o;
}

/* Two tilings (60 m from the origin, 85 m shifted by 17, 23): the same lines, each id once. */
static void test_tiling_independent(void)
{
    psimp_tile_options o;
    lines a, b;
    psimp_pointcloud shuffled;
    char *la[512], *lb[512], id[128], prev[128];
    size_t na, nb, i, cut_a, cut_b, ta, tb;
    make_town();
    o = town_options();
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    CHECK(run_tiling(&town_cloud, 0.0, 0.0, 60.0, &o, &a, &cut_a, &ta));
    shuffled = shuffle_cloud(&town_cloud);
    CHECK(run_tiling(&shuffled, 17.0, 23.0, 85.0, &o, &b, &cut_b, &tb));
    free_shuffled(&shuffled);
    CHECK(cut_a == 0 && cut_b == 0);
    CHECK(ta > tb && tb >= 4);
    na = split_lines(a.text, la, 512);
    nb = split_lines(b.text, lb, 512);
    CHECKM(na == nb && na >= 15, "%zu and %zu features", na, nb);
    prev[0] = '\0';
    for (i = 0; i < na && i < nb && i < 512; ++i) {
        CHECKM(strcmp(la[i], lb[i]) == 0, "feature %zu differs", i);
        CHECK(line_id(la[i], id, sizeof id));
        CHECKM(strcmp(prev, id) < 0, "id %s twice or out of order", id);
        memcpy(prev, id, strlen(id) + 1);
    }
    printf("  %zu features, %zu and %zu tiles\n", na, ta, tb);
    lines_free(&a);
    lines_free(&b);
}

/* The x range (metres, with the transform of o) of the vertices of a feature line. */
static int line_x_range(const char *line, const psimp_tile_options *o, double *lo, double *hi)
{
    const char *p = strstr(line, "\"vertices\":[");
    int n = 0;
    if (!p) return 0;
    p += strlen("\"vertices\":[");
    *lo = 1e300; *hi = -1e300;
    while (*p == '[' || *p == ',') {
        long long x, y, z;
        if (*p == ',') p++;
        if (sscanf(p, "[%lld,%lld,%lld]", &x, &y, &z) != 3) return 0;
        {
            double w = floor(o->translate[0]) + 0.001 * (double)x;
            if (w < *lo) *lo = w;
            if (w > *hi) *hi = w;
        }
        n++;
        p = strchr(p, ']');
        if (!p) return 0;
        p++;
    }
    return n > 0;
}

/* One house, reconstructed as one tile (r0, one), then as two tiles split through the middle of
 * its model (ra, a and rb, b) with the given overlap (0: the default). */
typedef struct split_run { psimp_tile_report r0, ra, rb; lines one, a, b; double width; } split_run;
static void split_house(double overlap, split_run *sr)
{
    synth_city s;
    psimp_pointcloud c;
    psimp_tile_options o = psimp_tile_options_default();
    double lo = 0, hi = 0, split;
    memset(sr, 0, sizeof *sr);
    CHECK(synth_city_make_scene(SYNTH_SCENE_HOUSE_TREE, 3, 6.0, &s) == 0);
    c = synth_city_cloud(&s);
    c.labels = NULL;
    o.translate[0] = floor(s.bounds[0]);
    o.translate[1] = floor(s.bounds[1]);
    CHECK(psimp_tile_reconstruct(&c, s.bounds[0] - 1, s.bounds[1] - 1, s.bounds[2] + 1, s.bounds[3] + 1, &o,
                                 lines_write, &sr->one, &sr->r0) == PSIMP_OK);
    CHECK(sr->one.text && line_x_range(sr->one.text, &o, &lo, &hi));
    split = 0.5 * (lo + hi);
    sr->width = hi - lo;
    o.overlap = overlap;
    CHECK(psimp_tile_reconstruct(&c, s.bounds[0] - 1, s.bounds[1] - 1, split, s.bounds[3] + 1, &o, lines_write,
                                 &sr->a, &sr->ra) == PSIMP_OK);
    CHECK(psimp_tile_reconstruct(&c, split, s.bounds[1] - 1, s.bounds[2] + 1, s.bounds[3] + 1, &o, lines_write,
                                 &sr->b, &sr->rb) == PSIMP_OK);
    synth_city_free(&s);
}
static void split_free(split_run *sr) { lines_free(&sr->one); lines_free(&sr->a); lines_free(&sr->b); }

/* Two tiles split through a house: both see it, its owner writes it, with the single tile's bytes. */
static void test_border_ownership(void)
{
    split_run sr;
    char *joined, *l1[16], *l2[16];
    size_t n1, n2, i;
    split_house(0.0, &sr);
    CHECKM(sr.r0.features >= 1 && sr.r0.owned >= 1 && sr.r0.cut == 0, "features %zu owned %zu cut %zu", sr.r0.features,
           sr.r0.owned, sr.r0.cut);
    CHECK(sr.width > 4.0);
    CHECK(sr.ra.components == sr.r0.components && sr.rb.components == sr.r0.components);
    CHECK(sr.ra.owned + sr.rb.owned == sr.r0.owned);
    CHECK(sr.ra.features + sr.rb.features == sr.r0.features);
    CHECK(sr.ra.cut == 0 && sr.rb.cut == 0);
    joined = (char *)malloc(sr.a.n + sr.b.n + 1);
    CHECK(joined != NULL);
    if (joined) {
        if (sr.a.n) memcpy(joined, sr.a.text, sr.a.n);
        if (sr.b.n) memcpy(joined + sr.a.n, sr.b.text, sr.b.n);
        joined[sr.a.n + sr.b.n] = '\0';
        n1 = split_lines(sr.one.text, l1, 16);
        n2 = split_lines(joined, l2, 16);
        CHECK(n1 == n2);
        for (i = 0; i < n1 && i < n2 && i < 16; ++i) CHECK(strcmp(l1[i], l2[i]) == 0);
        free(joined);
    }
    split_free(&sr);
}

/* An overlap too small for a building across the border: whichever tile owns a piece of it
 * counts it as cut and names it in diag (both may: each sees a cut piece whose box centre
 * falls in its own core, which is why the overlap must be large enough). */
static void test_small_overlap(void)
{
    split_run sr;
    split_house(2.0, &sr);
    CHECKM(sr.ra.cut + sr.rb.cut >= 1, "cut %zu + %zu", sr.ra.cut, sr.rb.cut);
    CHECK(strncmp(sr.ra.cut ? sr.ra.diag.message : sr.rb.diag.message, "building_", 9) == 0);
    CHECK(sr.ra.features + sr.rb.features >= 1);
    split_free(&sr);
}

/* Terrain alone, a tile far from the points, an empty cloud: PSIMP_OK and nothing written. */
static void test_no_building(void)
{
    synth_city s;
    psimp_pointcloud c, empty;
    psimp_tile_report rep;
    lines l;
    memset(&l, 0, sizeof l);
    memset(&empty, 0, sizeof empty);
    CHECK(synth_city_make_scene(SYNTH_SCENE_TERRAIN, 5, 4.0, &s) == 0);
    c = synth_city_cloud(&s);
    c.labels = NULL;
    CHECK(psimp_tile_reconstruct(&c, s.bounds[0], s.bounds[1], s.bounds[2], s.bounds[3], NULL, lines_write, &l, &rep) == PSIMP_OK);
    CHECKM(rep.features == 0 && rep.points == c.count && l.calls == 0, "features %zu points %zu of %zu", rep.features,
           rep.points, c.count);
    /* classified: the classes decide (a few misclassified points), not the filter */
    CHECK(rep.building_source == PSIMP_ROLES_CLASSES);
    CHECK(psimp_tile_reconstruct(&c, 1e5, 1e5, 1e5 + 100, 1e5 + 100, NULL, lines_write, &l, &rep) == PSIMP_OK);
    CHECK(rep.points == 0 && rep.features == 0 && l.calls == 0);
    CHECK(psimp_tile_reconstruct(&empty, 0, 0, 100, 100, NULL, lines_write, &l, &rep) == PSIMP_OK);
    CHECK(rep.points == 0 && rep.features == 0 && l.calls == 0);
    lines_free(&l);
    synth_city_free(&s);
}

/* The header and every feature line are JSON objects (the header's strict reader), one line
 * each, and carry what CityJSONSeq needs. */
static void test_lines_parse(void)
{
    psimp_tile_options o;
    psimp_tile_report rep;
    lines l;
    char *ls[512];
    size_t n, i;
    const char *head = "{\"type\":\"CityJSON\",\"version\":\"2.0\",\"transform\":{\"scale\":[0.001,0.001,0.001],"
                       "\"translate\":[";
    make_town();
    o = town_options();
    o.cityjson.reference_system = "https://www.opengis.net/def/crs/EPSG/0/28992";
    memset(&l, 0, sizeof l);
    CHECK(psimp_cityjsonseq_header_write(&o, lines_write, &l) == PSIMP_OK);
    CHECK(l.text && strncmp(l.text, head, strlen(head)) == 0);
    CHECK(l.text && strstr(l.text, "\"referenceSystem\":\"https://www.opengis.net/def/crs/EPSG/0/28992\"") != NULL);
    CHECK(psimp_tile_reconstruct(&town_cloud, 50, 40, 150, 120, &o, lines_write, &l, &rep) == PSIMP_OK);
    CHECK(rep.features >= 5 && rep.building_source == PSIMP_ROLES_CLASSES);
    n = split_lines(l.text, ls, 512);
    CHECK(n == rep.features + 1);
    for (i = 0; i < n && i < 512; ++i) {
        char id[128], key[200];
        CHECKM(psimp__json_is_object(ls[i], NULL) == PSIMP_OK, "line %zu does not parse", i);
        if (strncmp(ls[i], "{\"type\":\"CityJSON\"", 18) == 0) continue;
        CHECK(line_id(ls[i], id, sizeof id));
        snprintf(key, sizeof key, "\"CityObjects\":{\"%s\":{\"type\":\"Building\"", id);
        CHECK(strstr(ls[i], key) != NULL && strstr(ls[i], "\"vertices\":[[") != NULL);
    }
    lines_free(&l);
}

/* Without classes the tile's own roles give the buildings. */
static void test_without_classes(void)
{
    psimp_pointcloud c;
    psimp_tile_options o;
    psimp_tile_report rep;
    lines l;
    memset(&l, 0, sizeof l);
    make_town();
    o = town_options();
    c = town_cloud;
    c.classification = NULL;
    CHECK(psimp_tile_reconstruct(&c, 0, 0, 200, 160, &o, lines_write, &l, &rep) == PSIMP_OK);
    CHECKM(rep.building_source == PSIMP_ROLES_FILTER && rep.features >= 15, "source %d features %zu",
           rep.building_source, rep.features);
    lines_free(&l);
}

/* The town's footprints as GeoJSON: one MultiPolygon feature per building, a polygon a unit. */
static char *town_geojson(const synth_city *s)
{
    size_t cap = 4096 + s->unit_count * 512, n = 0, b, u;
    char *g = (char *)malloc(cap);
    if (!g) return NULL;
    n += (size_t)snprintf(g + n, cap - n, "{\"type\":\"FeatureCollection\",\"features\":[");
    for (b = 0; b < s->building_count; ++b) {
        int first = 1;
        n += (size_t)snprintf(g + n, cap - n, "%s{\"type\":\"Feature\",\"id\":\"b%03lu\",\"properties\":{\"n\":%lu},"
                              "\"geometry\":{\"type\":\"MultiPolygon\",\"coordinates\":[", b ? "," : "",
                              (unsigned long)b, (unsigned long)b);
        for (u = 0; u < s->unit_count; ++u) {
            const synth_unit *U = &s->units[u];
            double x[4], y[4];
            if ((size_t)U->building != b) continue;
            synth_city_to_world(&s->buildings[b], U->ox, U->oy, &x[0], &y[0]);
            synth_city_to_world(&s->buildings[b], U->ox + U->sx, U->oy, &x[1], &y[1]);
            synth_city_to_world(&s->buildings[b], U->ox + U->sx, U->oy + U->sy, &x[2], &y[2]);
            synth_city_to_world(&s->buildings[b], U->ox, U->oy + U->sy, &x[3], &y[3]);
            n += (size_t)snprintf(g + n, cap - n, "%s[[[%.17g,%.17g],[%.17g,%.17g],[%.17g,%.17g],[%.17g,%.17g],[%.17g,%.17g]]]",
                                  first ? "" : ",", x[0], y[0], x[1], y[1], x[2], y[2], x[3], y[3], x[0], y[0]);
            first = 0;
        }
        n += (size_t)snprintf(g + n, cap - n, "]}}");
    }
    snprintf(g + n, cap - n, "]}");
    return g;
}

/* With footprints the buildings are the features (named by their ids, their properties as
 * attributes), and the bytes do not depend on the tiling even without classes. */
static void test_footprints(void)
{
    psimp_tile_options o;
    psimp_footprints fp;
    psimp_pointcloud c;
    psimp_diag d;
    lines a, b;
    char *la[512], *lb[512], id[128], *g;
    size_t na, nb, i, cut_a, cut_b, ta, tb;
    make_town();
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    g = town_geojson(&town);
    CHECKM(g && psimp_footprints_parse(g, strlen(g), NULL, &fp, &d) == PSIMP_OK && fp.feature_count == town.building_count,
           "%s", d.message);
    free(g);
    o = town_options();
    o.reconstruct.footprints = &fp;
    c = town_cloud;
    c.classification = NULL;
    CHECK(run_tiling(&c, 0.0, 0.0, 60.0, &o, &a, &cut_a, &ta));
    CHECK(run_tiling(&c, 17.0, 23.0, 85.0, &o, &b, &cut_b, &tb));
    CHECK(cut_a == 0 && cut_b == 0);
    na = split_lines(a.text, la, 512);
    nb = split_lines(b.text, lb, 512);
    CHECKM(na == nb && na + 2 >= town.building_count && na <= town.building_count, "%zu and %zu features of %zu",
           na, nb, town.building_count);
    for (i = 0; i < na && i < nb && i < 512; ++i) {
        char key[200];
        CHECKM(strcmp(la[i], lb[i]) == 0, "feature %zu differs", i);
        CHECK(line_id(la[i], id, sizeof id) && id[0] == 'b' && strlen(id) == 4);
        snprintf(key, sizeof key, "\"%s\":{\"type\":\"Building\",\"attributes\":{\"n\":%d}", id, atoi(id + 1));
        CHECK(strstr(la[i], key) != NULL);
        CHECK(psimp__json_is_object(la[i], NULL) == PSIMP_OK);
    }
    lines_free(&a);
    lines_free(&b);
    psimp_footprints_free(&fp);
}

static int cancel_at_half(void *user, const char *stage, double f)
{
    (void)user;
    return !strcmp(stage, "tiles") && f >= 0.5;
}

/* Bad arguments, a failing callback, a cancel, options by name. */
static void test_errors(void)
{
    psimp_tile_options o = psimp_tile_options_default();
    psimp_tile_report rep;
    psimp_footprints fp;
    lines l;
    memset(&l, 0, sizeof l);
    memset(&fp, 0, sizeof fp);
    make_town();
    CHECK(psimp_tile_reconstruct(NULL, 0, 0, 1, 1, NULL, lines_write, &l, &rep) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_tile_reconstruct(&town_cloud, 0, 0, 1, 1, NULL, NULL, &l, &rep) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_tile_reconstruct(&town_cloud, 1, 0, 1, 1, NULL, lines_write, &l, &rep) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(rep.diag.message[0] != '\0');
    o.pad = -1.0;
    CHECK(psimp_tile_reconstruct(&town_cloud, 0, 0, 100, 100, &o, lines_write, &l, &rep) == PSIMP_ERR_INVALID_ARGUMENT);
    o = psimp_tile_options_default();
    fp.feature_count = 1;
    o.reconstruct.footprints = &fp;
    CHECK(psimp_tile_reconstruct(&town_cloud, 0, 0, 100, 100, &o, lines_write, &l, &rep) == PSIMP_ERR_INVALID_ARGUMENT);
    o = psimp_tile_options_default();
    o.cell = 1e-4;
    CHECK(psimp_tile_reconstruct(&town_cloud, 0, 0, 100, 100, &o, lines_write, &l, &rep) == PSIMP_ERR_TOO_LARGE);
    CHECK(l.calls == 0);
    o = town_options();
    l.fail_after = 1;
    CHECK(psimp_tile_reconstruct(&town_cloud, 0, 0, 200, 160, &o, lines_write, &l, &rep) == PSIMP_ERR_IO);
    CHECK(rep.failed_stage && !strcmp(rep.failed_stage, "write"));
    CHECK(psimp_cityjsonseq_header_write(&o, lines_write, &l) == PSIMP_ERR_IO);
    l.fail_after = 0;
    o.progress = cancel_at_half;
    CHECK(psimp_tile_reconstruct(&town_cloud, 0, 0, 200, 160, &o, lines_write, &l, &rep) == PSIMP_ERR_CANCELLED);
    CHECK(rep.features > 0 && rep.features < 27);
    lines_free(&l);
    /* options by name */
    psimp_tile_options_init(&o);
    CHECK(psimp_tile_options_size() == sizeof o);
    CHECK(psimp_tile_options_set(&o, "overlap", 30) == PSIMP_OK && o.overlap == 30.0);
    CHECK(psimp_tile_options_set(&o, "translate_x", -5) == PSIMP_OK && o.translate[0] == -5.0);
    CHECK(psimp_tile_options_set(&o, "no_simplify", 1) == PSIMP_OK && o.reconstruct.no_simplify == 1);
    CHECK(psimp_tile_options_set(&o, "decimals", 12) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_tile_options_set(&o, "cell", -1) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_tile_options_set(&o, "nonsense", 1) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_tile_overlap(NULL) == 0.5 * 100.0 + 5.0 + 2.0);
    CHECK(psimp_tile_overlap(&o) == 30.0);
}

/* Every allocation failure: _OUT_OF_MEMORY, nothing leaked, and then the same bytes. */
static void test_allocation_failures(void)
{
    synth_city s;
    psimp_pointcloud c;
    psimp_tile_options o = psimp_tile_options_default();
    psimp_tile_report rep;
    lines ref, l;
    psimp_result r = PSIMP_OK;
    memset(&ref, 0, sizeof ref);
    memset(&l, 0, sizeof l);
    CHECK(synth_city_make_scene(SYNTH_SCENE_HOUSE_TREE, 3, 2.0, &s) == 0);
    c = synth_city_cloud(&s);
    c.labels = NULL;
    o.reconstruct.no_simplify = 1;
    CHECK(psimp_tile_reconstruct(&c, s.bounds[0], s.bounds[1], s.bounds[2], s.bounds[3], &o, lines_write, &ref, &rep) == PSIMP_OK);
    CHECK(rep.features >= 1);
    FAULT_INJECT(r, { l.n = 0; if (l.text) l.text[0] = '\0';
                      r = psimp_tile_reconstruct(&c, s.bounds[0], s.bounds[1], s.bounds[2], s.bounds[3], &o, lines_write, &l, &rep);
                      if (r != PSIMP_OK) CHECK(rep.failed_stage != NULL); });
    CHECK(l.text && ref.text && strcmp(l.text, ref.text) == 0);
    FAULT_INJECT(r, { r = psimp_cityjsonseq_header_write(&o, lines_write, &l); });
    lines_free(&ref);
    lines_free(&l);
    synth_city_free(&s);
}

int main(void)
{
    RUN(test_tiling_independent);
    RUN(test_border_ownership);
    RUN(test_small_overlap);
    RUN(test_no_building);
    RUN(test_lines_parse);
    RUN(test_without_classes);
    RUN(test_footprints);
    RUN(test_errors);
    RUN(test_allocation_failures);
    synth_city_free(&town);
    return TEST_END();
}
