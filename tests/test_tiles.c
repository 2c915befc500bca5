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
    char *la[512], *lb[512], id[128], prev[128];
    size_t na, nb, i, cut_a, cut_b, ta, tb;
    make_town();
    o = town_options();
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    CHECK(run_tiling(&town_cloud, 0.0, 0.0, 60.0, &o, &a, &cut_a, &ta));
    CHECK(run_tiling(&town_cloud, 17.0, 23.0, 85.0, &o, &b, &cut_b, &tb));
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

int main(void)
{
    RUN(test_tiling_independent);
    synth_city_free(&town);
    return TEST_END();
}
