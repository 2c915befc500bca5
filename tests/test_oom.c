/* tests/test_oom.c - every allocation failure: psimp_reconstruct on three small scenes (two
 * generated buildings with the point roles; a house under a tree on sloping terrain with LAS
 * classes; a building without roles, the paper's setting) with the N-th allocation failing, for
 * every N up to the run's allocation count; then the same for the public entry points that
 * allocate and that the stage tests do not sweep (tests/test_*.c FAULT_INJECT covers the
 * readers, planes, segments, kinetic, simplify, graph cut, lift, mesh check, CityJSON writer,
 * footprints, roles, ground filter, terrain, SVG). Each failing call must return
 * PSIMP_ERR_OUT_OF_MEMORY, leave its outputs zeroed, and free everything: the allocator keeps
 * the size of every block in front of it, so live blocks AND live bytes must return to where
 * they were, and a size given to POLYSIMP_FREE / POLYSIMP_REALLOC must be the block's own.
 * The sweeps are complete: the scenes are small enough (under 1,400 allocations each) that every
 * N is tried; above N = 2000 the sweep would take every PSIMP_OOM_STRIDE-th N (default 1, all). */
#include "test.h"
static long oom_live_bytes;
static long oom_size_mismatch; /* frees or reallocs given a size other than the block's */
typedef union oom_head { size_t n; double d; void *p; long double ld; } oom_head;
static void *oom_malloc(void *ctx, size_t n)
{
    oom_head *h = (oom_head *)test_malloc(ctx, n + sizeof(oom_head));
    if (!h) return NULL;
    h->n = n;
    oom_live_bytes += (long)n;
    return h + 1;
}
static void *oom_realloc(void *ctx, void *q, size_t old, size_t n)
{
    oom_head *h, *g;
    size_t was;
    if (!q) return oom_malloc(ctx, n);
    h = (oom_head *)q - 1;
    was = h->n;
    if (old != was) oom_size_mismatch++;
    g = (oom_head *)test_realloc(ctx, h, was + sizeof(oom_head), n + sizeof(oom_head));
    if (!g) return NULL;
    g->n = n;
    oom_live_bytes += (long)n - (long)was;
    return g + 1;
}
static void oom_free(void *ctx, void *q, size_t size)
{
    oom_head *h;
    if (!q) return;
    h = (oom_head *)q - 1;
    if (size != 0 && size != h->n) oom_size_mismatch++;
    oom_live_bytes -= (long)h->n;
    test_free(ctx, h, size);
}
#undef POLYSIMP_MALLOC
#undef POLYSIMP_REALLOC
#undef POLYSIMP_FREE
#define POLYSIMP_MALLOC(ctx, size) oom_malloc((ctx), (size))
#define POLYSIMP_REALLOC(ctx, ptr, old_size, new_size) oom_realloc((ctx), (ptr), (old_size), (new_size))
#define POLYSIMP_FREE(ctx, ptr, size) oom_free((ctx), (ptr), (size))
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"

/* Scratch files go to build/ when run from the repository root, else to /tmp. */
static const char *tmp_dir = "build";
static char tmp_buf[256];
static const char *tmp_path(const char *name)
{
    snprintf(tmp_buf, sizeof tmp_buf, "%s/test_oom_%s", tmp_dir, name);
    return tmp_buf;
}
static void pick_tmp_dir(void)
{
    FILE *f = fopen(tmp_path("probe"), "wb");
    if (f) { fclose(f); remove(tmp_path("probe")); } else tmp_dir = "/tmp";
}

/* Which N to fail: every one up to 2000, then every oom_stride-th (1 unless PSIMP_OOM_STRIDE). */
static long oom_stride = 1;
static long oom_next(long k) { return k < 2000 ? k + 1 : k + oom_stride; }

/* OOM_SWEEP(res, setup, call, on_failure, cleanup): `setup` runs with no failure, then `call`
 * (which sets res) with allocation k failing, for k = 0, 1, ... until a run fails nothing (and
 * must then return PSIMP_OK). After a failed run `on_failure` checks the outputs are zeroed;
 * `cleanup` frees everything, after which live blocks and bytes must be as before `setup`.
 * `count` gets the number of allocations of the successful run. */
#define OOM_SWEEP(name, res, count, setup, call, on_failure, cleanup) do { \
    long k_, runs_ = 0; \
    for (k_ = 0; ; k_ = oom_next(k_)) { \
        long blocks0_ = test_live_blocks, bytes0_ = oom_live_bytes; int happened_; \
        test_alloc_reset(-1); setup; \
        test_alloc_reset(k_); call; happened_ = test_fail_happened; \
        if (!happened_) (count) = test_alloc_count; \
        test_alloc_reset(-1); runs_++; \
        if (happened_) { CHECKM((res) == PSIMP_ERR_OUT_OF_MEMORY, "%s: failing allocation %ld gave %s", name, k_, \
                                psimp_result_string(res)); on_failure; } \
        else CHECKM((res) == PSIMP_OK, "%s: no failure gave %s", name, psimp_result_string(res)); \
        cleanup; \
        CHECKM(test_live_blocks == blocks0_ && oom_live_bytes == bytes0_, \
               "%s: failing allocation %ld leaked %ld blocks, %ld bytes", name, k_, test_live_blocks - blocks0_, \
               oom_live_bytes - bytes0_); \
        if (!happened_) break; \
        if (test_failed_checks > 50) break; \
    } \
    printf("  %s: %ld allocations, %ld runs\n", name, (long)(count), runs_); \
} while (0)

static int mesh_zeroed(const psimp_mesh *m)
{
    return m->vertex_count == 0 && m->face_count == 0 && m->positions == NULL && m->face_offsets == NULL &&
           m->face_indices == NULL && m->face_group == NULL && m->groups == NULL && m->group_count == 0;
}

static void sweep_reconstruct(const char *name, const psimp_pointcloud *c, const psimp_reconstruct_options *o)
{
    psimp_mesh m;
    psimp_reconstruct_report rep;
    psimp_result r = PSIMP_OK;
    long n = 0;
    memset(&m, 0, sizeof m);
    OOM_SWEEP(name, r, n, (void)0, r = psimp_reconstruct(c, o, &m, &rep),
              { CHECK(mesh_zeroed(&m)); CHECK(rep.failed_stage != NULL); },
              { if (r == PSIMP_OK) CHECK(m.face_count > 0); psimp_mesh_free(&m); });
    CHECK(n > 100);
}

static void test_reconstruct_buildings(void)
{
    synth_options so = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    so.seed = 3;
    so.building_count = 2;
    so.density = 4.0;
    so.wall_density = 1.0;
    CHECK(synth_make(&so, &s) == 0);
    c = synth_cloud(&s);
    c.labels = NULL;
    sweep_reconstruct("two buildings, roles", &c, &o);
    /* the same cloud declared in feet: the copy in metres and the footprint-free scale back */
    o.unit_metres = 0.3048;
    o.no_simplify = 1;
    sweep_reconstruct("two buildings in feet", &c, &o);
    synth_free(&s);
}

static void test_reconstruct_house_tree(void)
{
    synth_city_options so;
    synth_city s;
    psimp_pointcloud c;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    CHECK(synth_city_scene_options(SYNTH_SCENE_HOUSE_TREE, 61, &so) == 0);
    so.size_x = so.size_y = 24.0;
    so.density = 3.0;
    CHECK(synth_city_make(&so, &s) == 0);
    c = synth_city_cloud(&s);
    c.labels = NULL;
    sweep_reconstruct("house and tree on terrain, LAS classes", &c, &o);
    o.no_simplify = 1;
    c.classification = NULL;
    sweep_reconstruct("house and tree, no classes, no simplification", &c, &o);
    /* without return numbers: the normal test, the roofs taking back points under the crown,
     * the hidden sides, the lift's cover */
    c.returns = NULL;
    sweep_reconstruct("house and tree, no classes, no returns, no simplification", &c, &o);
    synth_city_free(&s);
}

/* A facade 0.5 m inside the data's edge with classes and nothing behind it: the prism of a
 * building the edge cut (psimp_lift_scene), its search and its mesh under failing allocations. */
static void test_reconstruct_cut_facade(void)
{
    double xyz[3 * (31 * 31 + 20 * 15)];
    uint8_t cls[31 * 31 + 20 * 15];
    psimp_pointcloud c;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    size_t i, j, n = 0;
    for (j = 0; j <= 30; ++j)
        for (i = 0; i <= 30; ++i, ++n) {
            xyz[3 * n] = 0.5 * (double)i; xyz[3 * n + 1] = 0.5 * (double)j; xyz[3 * n + 2] = 0.01 * (double)((i + 2 * j) % 3);
            cls[n] = 2;
        }
    for (j = 0; j < 15; ++j)
        for (i = 0; i < 20; ++i, ++n) {
            xyz[3 * n] = 4.0 + 0.3 * (double)i; xyz[3 * n + 1] = 14.5 + 0.01 * (double)((i + j) % 3);
            xyz[3 * n + 2] = 0.5 + 0.5 * (double)j; cls[n] = 6;
        }
    memset(&c, 0, sizeof c);
    c.count = n;
    c.xyz = xyz;
    c.classification = cls;
    { /* the path is taken: the prism is the one building */
        psimp_mesh m;
        psimp_reconstruct_report rep;
        CHECK(psimp_reconstruct(&c, &o, &m, &rep) == PSIMP_OK && rep.lift.buildings == 1 && rep.lift.valid_solids == 1);
        psimp_mesh_free(&m);
    }
    sweep_reconstruct("a facade the data's edge cut", &c, &o);
}

/* The spire search's second path: a cone over a tower's whole top gets a plane at its eave (the
 * planes grow), so the sweep covers the growth and its failure (planes untouched). */
static void test_reject_conical_roof(void)
{
    synth_city s;
    psimp_pointcloud c;
    psimp_planes P;
    psimp_result r = PSIMP_OK;
    size_t dropped = 0, k, cones = 0, i, nb = 0;
    long n = 0;
    CHECK(synth_city_make_scene(SYNTH_SCENE_TOWER_CONE, 1, 0.0, &s) == 0);
    c = synth_city_cloud(&s);
    for (i = 0; i < c.count; ++i) /* the building points, as the pipeline gives them */
        if (c.classification[i] == 6) { memmove(c.xyz + 3 * nb, c.xyz + 3 * i, 3 * sizeof(double)); nb++; }
    c.count = nb;
    c.normals = NULL; c.labels = NULL; c.classification = NULL; c.returns = NULL;
    memset(&P, 0, sizeof P);
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK && psimp_planes_reject(&c, NULL, &P, &dropped) == PSIMP_OK);
    for (k = 0; k < P.plane_count; ++k) cones += P.planes[k].kind == PSIMP_PLANE_CONE;
    CHECKM(cones == 1, "%zu planes at conical roofs' eaves", cones);
    psimp_planes_free(&P);
    OOM_SWEEP("planes_reject, conical roof", r, n, CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK),
              r = psimp_planes_reject(&c, NULL, &P, &dropped), (void)0, psimp_planes_free(&P));
    synth_city_free(&s);
}

static void test_reconstruct_no_roles(void)
{
    synth_options so = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    so.seed = 3;
    so.building_count = 1;
    so.density = 3.0;
    CHECK(synth_make(&so, &s) == 0);
    c = synth_cloud(&s);
    c.labels = NULL;
    o.no_roles = 1;
    sweep_reconstruct("a building without roles", &c, &o);
    synth_free(&s);
}

/* The detection results of a small scene, made without failures, for the entry points below. */
typedef struct stages {
    synth_scene s;
    psimp_pointcloud c;
    psimp_planes P;
    psimp_segment_set S;
    psimp_partition part;
    psimp_point_roles roles;
} stages;
static void stages_make(stages *g)
{
    synth_options so = synth_options_default();
    memset(g, 0, sizeof *g);
    so.seed = 4;
    so.building_count = 1;
    so.density = 3.0;
    CHECK(synth_make(&so, &g->s) == 0);
    g->c = synth_cloud(&g->s);
    g->c.labels = NULL;
    CHECK(psimp_planes_detect(&g->c, NULL, &g->P) == PSIMP_OK);
    CHECK(psimp_segments_extract(&g->c, &g->P, NULL, &g->S) == PSIMP_OK);
    CHECK(psimp_kinetic_partition(g->S.segments, g->S.count, NULL, &g->part, NULL) == PSIMP_OK);
    CHECK(psimp_point_roles_compute(&g->c, NULL, &g->roles) == PSIMP_OK);
}
static void stages_free(stages *g)
{
    psimp_point_roles_free(&g->roles);
    psimp_partition_free(&g->part);
    psimp_segment_set_free(&g->S);
    psimp_planes_free(&g->P);
    synth_free(&g->s);
}

static void test_cloud_entry_points(void)
{
    stages g;
    psimp_result r = PSIMP_OK;
    long n = 0;
    psimp_kdtree kd;
    psimp_pointcloud sub;
    psimp_index *idx = NULL;
    psimp_planes P2;
    psimp_segment_set S2;
    size_t dropped = 0;
    stages_make(&g);
    OOM_SWEEP("kdtree_build", r, n, (void)0, r = psimp_kdtree_build(g.c.xyz, g.c.count, NULL, &kd),
              CHECK(kd.points == NULL && kd.count == 0), psimp_kdtree_free(&kd));
    OOM_SWEEP("pointcloud_subset", r, n, (void)0,
              r = psimp_pointcloud_subset(&g.c, g.roles.role, PSIMP_ROLE_BUILDING, NULL, &sub, &idx),
              CHECK(sub.xyz == NULL && sub.count == 0 && idx == NULL),
              { psimp_index_array_free(NULL, idx, sub.count); idx = NULL; psimp_pointcloud_free(&sub); });
    /* planes_reject and planes_expand change the planes in place: a fresh copy per run */
    memset(&P2, 0, sizeof P2);
    OOM_SWEEP("planes_reject", r, n, CHECK(psimp_planes_detect(&g.c, NULL, &P2) == PSIMP_OK),
              r = psimp_planes_reject(&g.c, NULL, &P2, &dropped), (void)0, psimp_planes_free(&P2));
    {
        psimp_index *map = (psimp_index *)malloc(g.c.count * sizeof(psimp_index));
        size_t i;
        for (i = 0; i < g.c.count; ++i) map[i] = (psimp_index)(2 * i);
        OOM_SWEEP("planes_expand", r, n, CHECK(psimp_planes_detect(&g.c, NULL, &P2) == PSIMP_OK),
                  r = psimp_planes_expand(&P2, map, 2 * g.c.count),
                  CHECK(P2.point_count == g.c.count), psimp_planes_free(&P2));
        free(map);
    }
    memset(&S2, 0, sizeof S2);
    OOM_SWEEP("segments_add_extent", r, n, CHECK(psimp_segments_extract(&g.c, &g.P, NULL, &S2) == PSIMP_OK),
              r = psimp_segments_add_extent(&S2, &g.c), CHECK(S2.count == g.S.count), psimp_segment_set_free(&S2));
    {
        psimp_terrain T;
        psimp_mesh m;
        memset(&m, 0, sizeof m);
        CHECK(psimp_terrain_build(g.c.xyz, g.c.count, NULL, 0.0, NULL, &T) == PSIMP_OK);
        OOM_SWEEP("terrain_mesh", r, n, (void)0, r = psimp_terrain_mesh(&T, NULL, NULL, NULL, &m),
                  CHECK(mesh_zeroed(&m)), psimp_mesh_free(&m));
        {
            double sp = 0.0;
            OOM_SWEEP("point_spacing", r, n, (void)0, r = psimp_point_spacing(&g.c, 1, NULL, &sp), (void)0, (void)0);
        }
        psimp_terrain_free(&T);
    }
    stages_free(&g);
}

static void test_partition_and_lift_entry_points(void)
{
    stages g;
    psimp_result r = PSIMP_OK;
    long n = 0;
    psimp_segment2 *ew = NULL;
    size_t ne = 0;
    psimp_mesh m;
    psimp_lift_input in;
    psimp_lift_labelling lab;
    psimp_plane3 *pl;
    size_t k;
    double e = 0.0, *der;
    stages_make(&g);
    memset(&m, 0, sizeof m);
    OOM_SWEEP("partition_edges_world", r, n, (void)0, r = psimp_partition_edges_world(&g.part, &ew, &ne),
              CHECK(ew == NULL && ne == 0), { psimp_partition_free_array(&g.part, ew, ne * sizeof(psimp_segment2)); ew = NULL; ne = 0; });
    OOM_SWEEP("partition_to_mesh", r, n, (void)0, r = psimp_partition_to_mesh(&g.part, 0.0, &m),
              CHECK(mesh_zeroed(&m)), psimp_mesh_free(&m));
    der = (double *)malloc(3 * g.part.line_count * sizeof(double));
    OOM_SWEEP("simplify_energy", r, n, (void)0, r = psimp_simplify_energy(&g.part, NULL, &e, der), (void)0, (void)0);
    free(der);
    pl = (psimp_plane3 *)malloc((g.P.plane_count + 1) * sizeof(psimp_plane3));
    for (k = 0; k < g.P.plane_count; ++k) pl[k] = g.P.planes[k].plane;
    memset(&in, 0, sizeof in);
    in.partition = &g.part;
    in.point_count = g.c.count;
    in.xyz = g.c.xyz;
    in.point_planes = g.P.labels;
    in.plane_count = g.P.plane_count;
    in.planes = pl;
    OOM_SWEEP("lift_label", r, n, (void)0, r = psimp_lift_label(&in, NULL, &lab),
              CHECK(lab.face_label == NULL && lab.label_abc == NULL && lab.face_count == 0), psimp_lift_labelling_free(&lab));
    CHECK(psimp_lift_label(&in, NULL, &lab) == PSIMP_OK);
    OOM_SWEEP("lift_mesh", r, n, (void)0, r = psimp_lift_mesh(&g.part, &lab, NULL, &m, NULL),
              CHECK(mesh_zeroed(&m)), psimp_mesh_free(&m));
    psimp_lift_labelling_free(&lab);
    OOM_SWEEP("lift_from_detection", r, n, (void)0, r = psimp_lift_from_detection(&g.c, &g.P, &g.S, &g.part, NULL, &m, NULL),
              CHECK(mesh_zeroed(&m)), psimp_mesh_free(&m));
    {
        psimp_planes P2;
        CHECK(psimp_planes_detect(&g.c, NULL, &P2) == PSIMP_OK);
        OOM_SWEEP("lift_scene", r, n, (void)0,
                  r = psimp_lift_scene(&g.c, &g.roles, &P2, &g.S, &g.part, NULL, &m, NULL),
                  CHECK(mesh_zeroed(&m)), psimp_mesh_free(&m));
        OOM_SWEEP("lift_scene (terrain alone)", r, n, (void)0,
                  r = psimp_lift_scene(&g.c, &g.roles, &P2, &g.S, NULL, NULL, &m, NULL),
                  CHECK(mesh_zeroed(&m)), psimp_mesh_free(&m));
        psimp_planes_free(&P2);
    }
    free(pl);
    stages_free(&g);
}

/* Writers and the file loaders: a failing allocation is PSIMP_ERR_OUT_OF_MEMORY, nothing left. */
static void test_file_entry_points(void)
{
    stages g;
    psimp_result r = PSIMP_OK;
    long n = 0;
    psimp_mesh m, m2;
    psimp_pointcloud c2;
    psimp_segment2 *sg = NULL;
    size_t ns = 0;
    psimp_footprints fp;
    FILE *f;
    stages_make(&g);
    memset(&m, 0, sizeof m);
    CHECK(psimp_lift_from_detection(&g.c, &g.P, &g.S, &g.part, NULL, &m, NULL) == PSIMP_OK);
    OOM_SWEEP("pointcloud_save_ply", r, n, (void)0, r = psimp_pointcloud_save_ply(tmp_path("c.ply"), &g.c, NULL, 0, NULL), (void)0, (void)0);
    OOM_SWEEP("pointcloud_load", r, n, (void)0, r = psimp_pointcloud_load(tmp_path("c.ply"), NULL, &c2, NULL),
              CHECK(c2.xyz == NULL && c2.count == 0), psimp_pointcloud_free(&c2));
    OOM_SWEEP("mesh_save obj", r, n, (void)0, r = psimp_mesh_save(tmp_path("m.obj"), &m, 0, NULL), (void)0, (void)0);
    OOM_SWEEP("mesh_load obj", r, n, (void)0, r = psimp_mesh_load(tmp_path("m.obj"), NULL, &m2, NULL),
              CHECK(mesh_zeroed(&m2)), psimp_mesh_free(&m2));
    OOM_SWEEP("mesh_save ply", r, n, (void)0, r = psimp_mesh_save(tmp_path("m.ply"), &m, 1, NULL), (void)0, (void)0);
    OOM_SWEEP("mesh_load ply", r, n, (void)0, r = psimp_mesh_load(tmp_path("m.ply"), NULL, &m2, NULL),
              CHECK(mesh_zeroed(&m2)), psimp_mesh_free(&m2));
    OOM_SWEEP("cityjson_save", r, n, (void)0, r = psimp_cityjson_save(tmp_path("m.city.json"), &m, NULL), (void)0, (void)0);
    OOM_SWEEP("svg_mesh_save", r, n, (void)0, r = psimp_svg_mesh_save(tmp_path("m.svg"), &m, NULL), (void)0, (void)0);
    OOM_SWEEP("svg_partition_save", r, n, (void)0, r = psimp_svg_partition_save(tmp_path("p.svg"), &g.part, NULL), (void)0, (void)0);
    OOM_SWEEP("segments_save_text", r, n, (void)0, r = psimp_segments_save_text(tmp_path("s.txt"), g.S.segments, g.S.count, NULL), (void)0, (void)0);
    OOM_SWEEP("segments_load_text", r, n, (void)0, r = psimp_segments_load_text(tmp_path("s.txt"), NULL, &sg, &ns, NULL),
              CHECK(sg == NULL && ns == 0), { psimp_segments_free_array(NULL, sg, ns); sg = NULL; ns = 0; });
    f = fopen(tmp_path("f.geojson"), "wb");
    CHECK(f != NULL);
    if (f) {
        fputs("{\"type\":\"FeatureCollection\",\"features\":[{\"type\":\"Feature\",\"id\":\"a\",\"properties\":{\"h\":3},"
              "\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[[0,0],[10,0],[10,8],[0,8],[0,0]],[[2,2],[3,2],[3,3],[2,2]]]}},"
              "{\"type\":\"Feature\",\"geometry\":{\"type\":\"MultiPolygon\",\"coordinates\":[[[[20,0],[30,0],[30,5],[20,0]]]]}}]}", f);
        fclose(f);
    }
    OOM_SWEEP("footprints_load", r, n, (void)0, r = psimp_footprints_load(tmp_path("f.geojson"), NULL, &fp, NULL),
              CHECK(fp.points == NULL && fp.feature_count == 0), psimp_footprints_free(&fp));
    remove(tmp_path("c.ply")); remove(tmp_path("m.obj")); remove(tmp_path("m.ply")); remove(tmp_path("m.city.json"));
    remove(tmp_path("m.svg")); remove(tmp_path("p.svg")); remove(tmp_path("s.txt")); remove(tmp_path("f.geojson"));
    psimp_mesh_free(&m);
    stages_free(&g);
}

/* The allocator's own bookkeeping: the sizes given back to FREE / REALLOC were the blocks'. */
static void test_sizes_given_back(void)
{
    CHECKM(oom_size_mismatch == 0, "%ld frees or reallocs named a size other than the block's", oom_size_mismatch);
}

int main(void)
{
    const char *st = getenv("PSIMP_OOM_STRIDE");
    if (st && atol(st) > 0) oom_stride = atol(st);
    pick_tmp_dir();
    RUN(test_reconstruct_buildings);
    RUN(test_reconstruct_house_tree);
    RUN(test_reconstruct_no_roles);
    RUN(test_reconstruct_cut_facade);
    RUN(test_reject_conical_roof);
    RUN(test_cloud_entry_points);
    RUN(test_partition_and_lift_entry_points);
    RUN(test_file_entry_points);
    RUN(test_sizes_given_back);
    return TEST_END();
}
