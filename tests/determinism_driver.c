/* tests/determinism_driver.c - runs a fixed set of stages on generated data and prints one
 * FNV-1a 64 hash per stage over the exact bytes of every output double and index, so that
 * tests/test_determinism.sh can compare builds (compilers, -O levels, C and C++, -march=native).
 * The inputs are hashed too: a difference there is the generator's, not the library's.
 * C99 that also compiles as C++ (-x c++ -std=c++11). Prints "stage NAME HASH COUNT" lines (COUNT: faces, points, segments or edges); exit 1 when
 * a stage fails. */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"
#include "simplify_scenes.h"
#include <stdio.h>
#include <stdint.h>

typedef struct hasher { uint64_t h; } hasher;
static void h_init(hasher *s) { s->h = 14695981039346656037ULL; }
static void h_bytes(hasher *s, const void *p, size_t n)
{
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; ++i) { s->h ^= b[i]; s->h *= 1099511628211ULL; }
}
static void h_double(hasher *s, double x) { h_bytes(s, &x, sizeof x); }
static void h_size(hasher *s, size_t x) { uint64_t v = (uint64_t)x; h_bytes(s, &v, sizeof v); }
static void h_index(hasher *s, psimp_index x) { h_bytes(s, &x, sizeof x); }
static void h_doubles(hasher *s, const double *x, size_t n) { size_t i; for (i = 0; i < n; ++i) h_double(s, x[i]); }
static void h_print(const char *stage, const hasher *s, size_t n)
{
    printf("stage %s %016llx %lu\n", stage, (unsigned long long)s->h, (unsigned long)n);
}

static int failures;
static int check(psimp_result r, const char *what)
{
    if (r == PSIMP_OK) return 1;
    printf("error %s: %s\n", what, psimp_result_string(r));
    failures++;
    return 0;
}

static void hash_partition(const char *stage, const psimp_partition *p)
{
    hasher s;
    size_t i;
    int k;
    h_init(&s);
    h_double(&s, p->frame.cx); h_double(&s, p->frame.cy); h_double(&s, p->frame.scale);
    h_doubles(&s, p->box, 4);
    h_size(&s, p->line_count); h_size(&s, p->vertex_count); h_size(&s, p->halfedge_count); h_size(&s, p->face_count);
    for (i = 0; i < p->line_count; ++i) {
        const psimp_partition_line *l = &p->lines[i];
        h_double(&s, l->line.a); h_double(&s, l->line.b); h_double(&s, l->line.c);
        for (k = 0; k < 6; ++k) h_double(&s, l->fidelity[k]);
        h_index(&s, l->segment_first); h_index(&s, l->segment_count); h_size(&s, (size_t)l->is_boundary);
    }
    for (i = 0; i < p->vertex_count; ++i) {
        h_double(&s, p->vertices[i].x); h_double(&s, p->vertices[i].y);
        h_index(&s, p->vertices[i].line0); h_index(&s, p->vertices[i].line1);
    }
    for (i = 0; i < p->halfedge_count; ++i) {
        h_index(&s, p->halfedges[i].origin); h_index(&s, p->halfedges[i].line);
        h_index(&s, p->halfedges[i].twin); h_index(&s, p->halfedges[i].face);
    }
    for (i = 0; i < p->face_count; ++i) { h_index(&s, p->faces[i].first); h_index(&s, p->faces[i].count); }
    for (i = 0; i < p->line_segment_count; ++i) h_index(&s, p->line_segments[i]);
    h_print(stage, &s, p->face_count);
}

static void hash_mesh(const char *stage, const psimp_mesh *m)
{
    hasher s;
    size_t i;
    h_init(&s);
    h_size(&s, m->vertex_count); h_size(&s, m->face_count); h_size(&s, m->group_count);
    h_doubles(&s, m->positions, 3 * m->vertex_count);
    if (m->face_count) {
        for (i = 0; i <= m->face_count; ++i) h_index(&s, m->face_offsets[i]);
        for (i = 0; i < m->face_offsets[m->face_count]; ++i) h_index(&s, m->face_indices[i]);
        if (m->face_group) for (i = 0; i < m->face_count; ++i) h_index(&s, m->face_group[i]);
    }
    for (i = 0; i < m->group_count; ++i) {
        h_bytes(&s, m->groups[i].name, strlen(m->groups[i].name));
        h_size(&s, (size_t)m->groups[i].kind); h_index(&s, m->groups[i].building);
    }
    h_print(stage, &s, m->face_count);
}

static void hash_cloud(const char *stage, const psimp_pointcloud *c)
{
    hasher s;
    h_init(&s);
    h_size(&s, c->count);
    h_doubles(&s, c->xyz, 3 * c->count);
    if (c->classification) h_bytes(&s, c->classification, c->count);
    if (c->returns) h_bytes(&s, c->returns, c->count);
    h_print(stage, &s, c->count);
}

static void hash_segments(const char *stage, const psimp_segment2 *g, size_t n)
{
    hasher s;
    size_t i;
    h_init(&s);
    h_size(&s, n);
    for (i = 0; i < n; ++i) { h_double(&s, g[i].x0); h_double(&s, g[i].y0); h_double(&s, g[i].x1); h_double(&s, g[i].y1); }
    h_print(stage, &s, n);
}

/* Kinetic partition and simplification of building-like segments. */
static void stage_partition(void)
{
    scene_segs g;
    psimp_partition p;
    psimp_kinetic_options ko = psimp_kinetic_options_default();
    memset(&p, 0, sizeof p);
    scene_segs_city(12, 11, &g);
    hash_segments("segments_input", g.s, (size_t)g.n);
    ko.crossings = 2;
    if (check(psimp_kinetic_partition(g.s, (size_t)g.n, &ko, &p, NULL), "kinetic")) {
        hash_partition("kinetic", &p);
        if (check(psimp_simplify(&p, NULL, NULL), "simplify")) hash_partition("simplify", &p);
    }
    psimp_partition_free(&p);
    free(g.s);
}

/* The realistic scene: ground filter, then the whole pipeline with its defaults. */
static void stage_city(void)
{
    synth_city city;
    synth_city_options o = synth_city_options_default();
    psimp_pointcloud c;
    psimp_mesh m;
    uint8_t *cls;
    o.seed = 5; o.size_x = 60.0; o.size_y = 60.0; o.density = 8.0;
    o.houses = 2; o.rows = 1; o.row_units = 3; o.trees = 2; o.trees_touching = 1; o.hedges = 1; o.cars = 1; o.occlusions = 1;
    memset(&m, 0, sizeof m);
    if (synth_city_make(&o, &city) != 0) { printf("error synth_city_make\n"); failures++; return; }
    c = synth_city_cloud(&city);
    hash_cloud("city_input", &c);
    cls = (uint8_t *)malloc(c.count ? c.count : 1);
    if (cls && check(psimp_ground_filter(&c, NULL, cls), "ground_filter")) {
        hasher s;
        h_init(&s);
        h_bytes(&s, cls, c.count);
        h_print("ground_filter", &s, c.count);
    }
    free(cls);
    if (check(psimp_reconstruct(&c, NULL, &m, NULL), "reconstruct_city")) hash_mesh("reconstruct_city", &m);
    psimp_mesh_free(&m);
    synth_city_free(&city);
}

/* Buildings alone, as in the paper: every point a building point (no_roles). */
static void stage_no_roles(void)
{
    synth_scene sc;
    synth_options o = synth_options_default();
    psimp_reconstruct_options ro = psimp_reconstruct_options_default();
    psimp_pointcloud c;
    psimp_mesh m;
    o.seed = 3; o.building_count = 3;
    memset(&m, 0, sizeof m);
    if (synth_make(&o, &sc) != 0) { printf("error synth_make\n"); failures++; return; }
    c = synth_cloud(&sc);
    c.labels = NULL;
    hash_cloud("buildings_input", &c);
    ro.no_roles = 1;
    if (check(psimp_reconstruct(&c, &ro, &m, NULL), "reconstruct_no_roles")) hash_mesh("reconstruct_no_roles", &m);
    psimp_mesh_free(&m);
    synth_free(&sc);
}

/* Alpha-expansion on a random grid: dense unaries, Potts weights. */
static void stage_graphcut(void)
{
    enum { W = 24, H = 24, K = 5 };
    static double unary[W * H * K], weights[2 * W * H];
    static psimp_index edges[4 * W * H], labels[W * H];
    unsigned long long r = 0x9E3779B97F4A7C15ULL;
    size_t i, ne = 0;
    int x, y;
    double before = 0, after = 0;
    psimp_graphcut_problem p;
    hasher s;
    for (i = 0; i < (size_t)(W * H * K); ++i) {
        r ^= r >> 12; r ^= r << 25; r ^= r >> 27;
        unary[i] = (double)((r * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0) * 3.0;
    }
    for (y = 0; y < H; ++y)
        for (x = 0; x < W; ++x) {
            int k;
            for (k = 0; k < 2; ++k) {
                int nx = x + (k == 0), ny = y + (k == 1);
                if (nx >= W || ny >= H) continue;
                r ^= r >> 12; r ^= r << 25; r ^= r >> 27;
                edges[2 * ne] = (psimp_index)(y * W + x); edges[2 * ne + 1] = (psimp_index)(ny * W + nx);
                weights[ne] = 0.2 + (double)((r * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
                ne++;
            }
        }
    for (i = 0; i < (size_t)(W * H); ++i) labels[i] = PSIMP_NONE;
    memset(&p, 0, sizeof p);
    p.node_count = W * H; p.label_count = K; p.edge_count = ne;
    p.unary_dense = unary; p.edge_nodes = edges; p.edge_weights = weights;
    if (!check(psimp_graphcut_expand(&p, NULL, labels, &before, &after), "graphcut")) return;
    h_init(&s);
    for (i = 0; i < (size_t)(W * H); ++i) h_index(&s, labels[i]);
    h_double(&s, before); h_double(&s, after);
    h_print("graphcut", &s, ne);
}

int main(void)
{
    stage_partition();
    stage_graphcut();
    stage_no_roles();
    stage_city();
    return failures ? 1 : 0;
}
