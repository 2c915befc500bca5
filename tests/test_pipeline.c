/* tests/test_pipeline.c - psimp_reconstruct on generated scenes with ground truth
 * (examples/psimp_synth.h): facet counts, RMS distance of the points to the mesh, exact right
 * angles of the footprints, simplification on versus off, mesh validity, determinism, errors.
 *
 * Measures (printed as "metric ..." lines):
 *   facets: output roof + wall faces of the buildings (footprints and ground cells left out), to
 *     compare with the ground truth's roof facets + footprint and step edges (one wall each).
 *   rms: root mean square of the distance from every input point except the generator's
 *     outliers to the nearest output face (exact point-polygon distance).
 *   right angles: corners of the building outlines (footprint faces) within 10 degrees of 90
 *     must be within 1e-4 degrees of it. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"
#include "psimp_eval.h"
#include "soak_case.h"

/* RMS distance of the points (the generator's outliers left out) to the nearest face, exact
 * point-polygon distances through examples/psimp_eval.h's face hierarchy. */
static double mesh_rms(const psimp_mesh *m, const synth_scene *s)
{
    psimp_eval_index ix;
    size_t i, n = 0, f;
    double sum = 0;
    if (psimp_eval_index_build(m, &ix) != PSIMP_OK) return HUGE_VAL;
    for (i = 0; i < s->point_count; ++i) {
        double d;
        if (s->truth[i] == SYNTH_OUTLIER) continue;
        d = m->face_count ? psimp_eval_index_distance(&ix, s->xyz + 3 * i, &f) : 1e3;
        sum += d * d;
        n++;
    }
    psimp_eval_index_free(&ix);
    return n ? sqrt(sum / (double)n) : 0;
}

/* Building roof + wall faces. */
static size_t building_facets(const psimp_mesh *m)
{
    size_t f, n = 0;
    for (f = 0; f < m->face_count; ++f) {
        const psimp_mesh_group *g = &m->groups[m->face_group[f]];
        if (g->building != PSIMP_NONE && (g->kind == PSIMP_SURFACE_ROOF || g->kind == PSIMP_SURFACE_WALL)) n++;
    }
    return n;
}

static size_t truth_facets(const synth_scene *s)
{
    size_t e, n = s->facet_count;
    for (e = 0; e < s->edge_count; ++e)
        if (s->edges[e].kind == SYNTH_EDGE_FOOTPRINT || s->edges[e].kind == SYNTH_EDGE_STEP) n++;
    return n;
}

/* Corners of building footprint faces whose two sides are outline edges (not shared with another
 * footprint face) and whose angle is within 10 degrees of 90: count and worst deviation. */
static void right_angles(const psimp_mesh *m, size_t *count, double *worst_deg)
{
    size_t f, g, i, j;
    *count = 0;
    *worst_deg = 0;
    for (f = 0; f < m->face_count; ++f) {
        const psimp_mesh_group *gr = &m->groups[m->face_group[f]];
        size_t s = m->face_offsets[f], n = m->face_offsets[f + 1] - s;
        if (gr->kind != PSIMP_SURFACE_GROUND || gr->building == PSIMP_NONE) continue;
        for (i = 0; i < n; ++i) {
            psimp_index a = m->face_indices[s + (i + n - 1) % n], b = m->face_indices[s + i], c = m->face_indices[s + (i + 1) % n];
            const double *A = m->positions + 3 * (size_t)a, *B = m->positions + 3 * (size_t)b, *C = m->positions + 3 * (size_t)c;
            double u[2], v[2], cosang, dev;
            int shared = 0;
            for (g = 0; g < m->face_count && !shared; ++g) { /* is edge a-b or b-c in another footprint face? */
                size_t s2 = m->face_offsets[g], n2 = m->face_offsets[g + 1] - s2;
                if (g == f || m->face_group[g] != m->face_group[f]) continue;
                for (j = 0; j < n2; ++j) {
                    psimp_index x = m->face_indices[s2 + j], y = m->face_indices[s2 + (j + 1) % n2];
                    if ((x == b && (y == a || y == c)) || (y == b && (x == a || x == c))) shared = 1;
                }
            }
            if (shared) continue;
            u[0] = A[0] - B[0]; u[1] = A[1] - B[1]; v[0] = C[0] - B[0]; v[1] = C[1] - B[1];
            cosang = (u[0] * v[0] + u[1] * v[1]) / (sqrt(u[0] * u[0] + u[1] * u[1]) * sqrt(v[0] * v[0] + v[1] * v[1]));
            dev = fabs(90.0 - acos(cosang < -1 ? -1 : (cosang > 1 ? 1 : cosang)) * 180.0 / 3.14159265358979323846);
            if (dev > 10.0) continue;
            (*count)++;
            if (dev > *worst_deg) *worst_deg = dev;
        }
    }
}

typedef struct metrics {
    psimp_result r;
    size_t facets, truth, points, right_count, buildings_out, buildings_truth;
    double rms, worst_right;
    int valid;
    psimp_mesh_check_report check;
} metrics;

static void run_scene(unsigned roof_mask, unsigned long long seed, int buildings, int simplify, metrics *mt)
{
    synth_options so = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh m;
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    memset(mt, 0, sizeof(*mt));
    so.seed = seed;
    so.building_count = buildings;
    so.roof_mask = roof_mask;
    CHECK(synth_make(&so, &s) == 0);
    c = synth_cloud(&s);
    c.labels = NULL;
    o.no_simplify = !simplify;
    mt->r = psimp_reconstruct(&c, &o, &m, &rep);
    CHECKM(mt->r == PSIMP_OK, "reconstruct: %s at stage %s", psimp_result_string(mt->r),
           rep.failed_stage ? rep.failed_stage : "?");
    mt->points = s.point_count;
    mt->truth = truth_facets(&s);
    mt->buildings_truth = s.building_count;
    if (mt->r == PSIMP_OK) {
        mt->facets = building_facets(&m);
        mt->rms = mesh_rms(&m, &s);
        mt->buildings_out = rep.lift.buildings;
        right_angles(&m, &mt->right_count, &mt->worst_right);
        co.require_closed = 1;
        CHECK(psimp_mesh_check(&m, &co, &mt->check) == PSIMP_OK);
        mt->valid = mt->check.valid;
        /* every building its own valid solid, and the lift counted them the same */
        CHECKM(mt->check.valid_shells == rep.lift.buildings && rep.lift.valid_solids == rep.lift.buildings,
               "valid solids %zu (lift %zu) of %zu buildings", mt->check.valid_shells, rep.lift.valid_solids,
               rep.lift.buildings);
    }
    printf("metric roofs=%x seed=%llu simplify=%d points=%zu facets=%zu truth=%zu rms=%.4f bound=%.4f "
           "buildings=%zu/%zu right_angles=%zu worst_deg=%.3g valid=%d problems=%zu\n", roof_mask, seed, simplify,
           mt->points, mt->facets, mt->truth, mt->rms, 2 * so.sigma + 0.05, mt->buildings_out, mt->buildings_truth,
           mt->right_count, mt->worst_right, mt->valid, mt->check.problem_count);
    psimp_mesh_free(&m);
    synth_free(&s);
}

/* 10 buildings of one roof type (over two scenes of 5). */
static void quality(unsigned roof)
{
    metrics a, b;
    run_scene(roof, 11, 5, 1, &a);
    run_scene(roof, 12, 5, 1, &b);
    CHECKM(a.facets + b.facets <= 1.5 * (double)(a.truth + b.truth), "facets %zu > 1.5 x %zu", a.facets + b.facets,
           a.truth + b.truth);
    CHECKM(a.rms <= 2 * 0.05 + 0.05 && b.rms <= 2 * 0.05 + 0.05, "rms %.4f %.4f > 0.15", a.rms, b.rms);
    CHECKM(a.right_count > 0 && a.worst_right <= 1e-4 && b.worst_right <= 1e-4, "right angles off by %.3g / %.3g deg",
           a.worst_right, b.worst_right);
    CHECKM(a.valid && b.valid, "mesh check: %zu, %zu problems (first kinds %d, %d)", a.check.problem_count,
           b.check.problem_count, a.check.problem_count ? a.check.problems[0].kind : 0,
           b.check.problem_count ? b.check.problems[0].kind : 0);
}
static void test_quality_flat(void) { quality(SYNTH_ROOF_FLAT); }
static void test_quality_gabled(void) { quality(SYNTH_ROOF_GABLED); }
static void test_quality_hipped(void) { quality(SYNTH_ROOF_HIPPED); }
static void test_quality_shed(void) { quality(SYNTH_ROOF_SHED); }

/* Simplification on versus off, the paper's claim of figure 10 for a whole city: over ten mixed
 * scenes of 8 buildings, no more facets over the ten together (within 1%), and on every scene an
 * RMS at most 10% higher.
 * (Per scene the facet counts are within a few of each other, and so are the sums: the segment
 * stage already regularizes, and the lift merges cells of one plane, so what the simplification
 * saves in lines it rarely saves in facets; the sums move by a few facets with any change of the
 * planes, either way.) */
static void test_simplify_on_off(void)
{
    size_t sum_on = 0, sum_off = 0, fewer = 0;
    unsigned long long seed;
    for (seed = 21; seed <= 30; ++seed) {
        metrics on, off;
        run_scene(SYNTH_ROOF_ALL, seed, 8, 1, &on);
        run_scene(SYNTH_ROOF_ALL, seed, 8, 0, &off);
        sum_on += on.facets;
        sum_off += off.facets;
        fewer += on.facets < off.facets;
        CHECKM(on.rms <= 1.1 * off.rms, "seed %llu: rms on %.4f, off %.4f", seed, on.rms, off.rms);
        CHECK(on.valid && off.valid);
    }
    printf("  on / off: %zu / %zu facets over ten scenes, fewer on %zu of them\n", sum_on, sum_off, fewer);
    CHECKM((double)sum_on <= 1.01 * (double)sum_off, "facets on %zu, off %zu", sum_on, sum_off);
}

static int cancel_in_lift(void *user, const char *stage, double f)
{
    (void)user; (void)f;
    return strcmp(stage, "lift") == 0;
}

/* Two generated buildings (seed 5), their points without the true labels. */
static void two_buildings(synth_scene *s, psimp_pointcloud *c)
{
    synth_options so = synth_options_default();
    so.seed = 5;
    so.building_count = 2;
    CHECK(synth_make(&so, s) == 0);
    *c = synth_cloud(s);
    c->labels = NULL;
}

static void test_determinism_and_errors(void)
{
    synth_scene s;
    psimp_pointcloud c;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh a, b;
    psimp_result r;
    two_buildings(&s, &c);
    CHECK(psimp_reconstruct(&c, NULL, &a, &rep) == PSIMP_OK);
    CHECK(psimp_reconstruct(&c, NULL, &b, NULL) == PSIMP_OK);
    CHECK(a.vertex_count == b.vertex_count && a.face_count == b.face_count && a.face_count > 0);
    if (a.vertex_count == b.vertex_count && a.face_count == b.face_count && a.face_count > 0) {
        CHECK(memcmp(a.positions, b.positions, a.vertex_count * 3 * sizeof(double)) == 0);
        CHECK(memcmp(a.face_indices, b.face_indices, a.face_offsets[a.face_count] * sizeof(psimp_index)) == 0);
    }
    CHECK(rep.faces == a.face_count && rep.points == s.point_count && rep.failed_stage == NULL);
    psimp_mesh_free(&a);
    psimp_mesh_free(&b);
    o.progress = cancel_in_lift;
    r = psimp_reconstruct(&c, &o, &a, &rep);
    CHECK(r == PSIMP_ERR_CANCELLED && a.face_count == 0 && rep.failed_stage && strcmp(rep.failed_stage, "lift") == 0);
    CHECK(psimp_reconstruct(NULL, NULL, &a, &rep) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_reconstruct(&c, NULL, NULL, &rep) == PSIMP_ERR_INVALID_ARGUMENT);
    synth_free(&s);
}

/* What the stage callback saw: the names in order, the lifted partition's polygons, and the
 * buildings at "lift"; cancel_at names the stage to cancel in (or NULL). */
typedef struct stage_log {
    char names[160];
    size_t polygons_simplify, buildings_lift, faces_lift;
    int partition_missing;
    const char *cancel_at;
} stage_log;

static int log_stage(void *user, const psimp_reconstruct_stage *st)
{
    stage_log *L = (stage_log *)user;
    if (strlen(L->names) + strlen(st->name) + 2 < sizeof L->names) {
        if (L->names[0]) strcat(L->names, " ");
        strcat(L->names, st->name);
    }
    if (!st->report || !st->cloud) L->partition_missing = 1;
    if (!strcmp(st->name, "kinetic") || !strcmp(st->name, "simplify")) {
        if (!st->partition || !st->segments || !st->planes) L->partition_missing = 1;
        else if (!strcmp(st->name, "simplify")) L->polygons_simplify = st->partition->face_count;
    }
    if (!strcmp(st->name, "simplify") && !(st->epsilon > 0.0)) L->partition_missing = 1;
    if (!strcmp(st->name, "lift")) {
        L->buildings_lift = st->report->lift.buildings;
        L->faces_lift = st->mesh ? st->mesh->face_count : 0;
    }
    return L->cancel_at && !strcmp(L->cancel_at, st->name);
}

/* psimp_reconstruct's on_stage: every stage reported once, in order, with what it made (the
 * command line's stats lines and pictures come from it); a non-zero return cancels there. */
static void test_stage_callback(void)
{
    synth_scene s;
    psimp_pointcloud c, flat;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh m;
    stage_log L;
    double *xyz;
    size_t i;
    two_buildings(&s, &c);
    memset(&L, 0, sizeof L);
    o.on_stage = log_stage;
    o.on_stage_user = &L;
    CHECK(psimp_reconstruct(&c, &o, &m, &rep) == PSIMP_OK);
    CHECKM(strcmp(L.names, "classes planes segments kinetic simplify lift") == 0, "stages: %s", L.names);
    CHECK(!L.partition_missing && L.polygons_simplify == rep.polygons_out && L.buildings_lift == rep.lift.buildings);
    CHECK(L.faces_lift == m.face_count && rep.lift.buildings > 0);
    psimp_mesh_free(&m);
    /* without the simplification its stage is still reported, with the kinetic partition */
    memset(&L, 0, sizeof L);
    o.no_simplify = 1;
    CHECK(psimp_reconstruct(&c, &o, &m, &rep) == PSIMP_OK);
    CHECKM(strcmp(L.names, "classes planes segments kinetic simplify lift") == 0, "stages: %s", L.names);
    CHECK(L.polygons_simplify == rep.kinetic_polygons && !rep.simplified);
    psimp_mesh_free(&m);
    o.no_simplify = 0;
    /* a cancel stops the run in that stage, the mesh empty */
    memset(&L, 0, sizeof L);
    L.cancel_at = "kinetic";
    CHECK(psimp_reconstruct(&c, &o, &m, &rep) == PSIMP_ERR_CANCELLED);
    CHECK(m.face_count == 0 && rep.failed_stage && strcmp(rep.failed_stage, "kinetic") == 0);
    CHECKM(strcmp(L.names, "classes planes segments kinetic") == 0, "stages: %s", L.names);
    /* with no_roles there is no classes stage */
    memset(&L, 0, sizeof L);
    o.no_roles = 1;
    CHECK(psimp_reconstruct(&c, &o, &m, &rep) == PSIMP_OK);
    CHECKM(strcmp(L.names, "planes segments kinetic simplify lift") == 0, "stages: %s", L.names);
    psimp_mesh_free(&m);
    o.no_roles = 0;
    synth_free(&s);
    /* bare flat ground: no segment, so no partition: the terrain is lifted alone */
    xyz = (double *)malloc(3 * 400 * sizeof(double));
    CHECK(xyz != NULL);
    if (!xyz) return;
    for (i = 0; i < 400; ++i) {
        xyz[3 * i] = (double)(i % 20);
        xyz[3 * i + 1] = (double)(i / 20);
        xyz[3 * i + 2] = 0.01 * (double)((i * 7) % 3);
    }
    memset(&flat, 0, sizeof flat);
    flat.count = 400;
    flat.xyz = xyz;
    memset(&L, 0, sizeof L);
    CHECK(psimp_reconstruct(&flat, &o, &m, &rep) == PSIMP_OK);
    CHECKM(strcmp(L.names, "classes planes segments lift") == 0, "stages: %s", L.names);
    CHECK(L.buildings_lift == 0 && L.faces_lift == m.face_count && m.face_count > 0);
    psimp_mesh_free(&m);
    free(xyz);
}

/* Soak runs (tests/soak_case.h) that once gave a sliver face under psimp_mesh_check's area
 * tolerance in a footprint or a roof (a cell filling a notch of its region was left a polygon of
 * its own): every mesh valid, every building a closed valid solid. */
static void test_soak_slivers(void)
{
    static const unsigned long long seeds[4] = {5905, 6178, 7611, 8084};
    size_t i;
    for (i = 0; i < 4; ++i) {
        soak_case c;
        synth_scene s;
        synth_city cs;
        psimp_pointcloud cloud;
        psimp_mesh m;
        psimp_reconstruct_report rep;
        psimp_mesh_check_options co = psimp_mesh_check_options_default();
        psimp_mesh_check_report cr;
        soak_draw(seeds[i], &c);
        CHECK(soak_scene(&c, &s, &cs, &cloud) == 0);
        CHECK(psimp_reconstruct(&cloud, &c.o, &m, &rep) == PSIMP_OK);
        co.require_closed = 1;
        CHECK(psimp_mesh_check(&m, &co, &cr) == PSIMP_OK);
        CHECKM(cr.valid && cr.degenerate_faces == 0, "seed %llu: %zu problems, %zu degenerate faces", seeds[i],
               cr.problem_count, cr.degenerate_faces);
        CHECKM(rep.lift.buildings > 0 && cr.valid_shells == rep.lift.buildings, "seed %llu: %zu valid of %zu buildings",
               seeds[i], cr.valid_shells, rep.lift.buildings);
        psimp_mesh_free(&m);
        synth_free(&s);
        synth_city_free(&cs);
    }
}

/* The lift alone on ideal partitions: the kinetic partition of the ground-truth edges (footprint,
 * step, ridge), detected planes, p_e = 1 on footprints and steps and 0 on ridges. Separates the
 * lift's quality from segment extraction and simplification. 10 buildings of each roof type. */
static void lift_on_truth(unsigned roof, unsigned long long seed, metrics *mt)
{
    synth_options so = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_planes planes;
    psimp_partition part;
    psimp_segment_set set;
    psimp_mesh m;
    psimp_lift_report lr;
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    size_t i;
    memset(mt, 0, sizeof(*mt));
    so.seed = seed;
    so.building_count = 10;
    so.roof_mask = roof;
    CHECK(synth_make(&so, &s) == 0);
    c = synth_cloud(&s);
    c.labels = NULL;
    CHECK(psimp_planes_detect(&c, NULL, &planes) == PSIMP_OK);
    memset(&set, 0, sizeof set);
    set.count = s.edge_count + 2;
    set.segments = (psimp_segment2 *)malloc((s.edge_count + 2) * sizeof(psimp_segment2));
    set.facade_likelihood = (double *)malloc((s.edge_count + 2) * sizeof(double));
    for (i = 0; i < s.edge_count; ++i) {
        set.segments[i] = s.edges[i].seg;
        set.facade_likelihood[i] = s.edges[i].kind == SYNTH_EDGE_RIDGE ? 0.0 : 1.0;
    }
    for (i = 0; i < 2; ++i) { /* two diagonal-corner ticks so the box covers every point */
        psimp_segment2 *g = &set.segments[s.edge_count + i];
        g->x0 = s.bounds[2 * i] - 1.0; g->y0 = s.bounds[2 * i + 1] - 1.0;
        g->x1 = s.bounds[2 * i] + (i ? -1.5 : 1.5); g->y1 = s.bounds[2 * i + 1] - 1.0;
        set.facade_likelihood[s.edge_count + i] = 0.0;
    }
    CHECK(psimp_kinetic_partition(set.segments, set.count, NULL, &part, NULL) == PSIMP_OK);
    mt->r = psimp_lift_from_detection(&c, &planes, &set, &part, NULL, &m, &lr);
    CHECK(mt->r == PSIMP_OK);
    mt->truth = truth_facets(&s);
    mt->points = s.point_count;
    mt->buildings_truth = s.building_count;
    if (mt->r == PSIMP_OK) {
        mt->facets = building_facets(&m);
        mt->rms = mesh_rms(&m, &s);
        mt->buildings_out = lr.buildings;
        right_angles(&m, &mt->right_count, &mt->worst_right);
        co.require_closed = 1;
        CHECK(psimp_mesh_check(&m, &co, &mt->check) == PSIMP_OK);
    }
    printf("metric truth-partition roofs=%x seed=%llu points=%zu facets=%zu truth=%zu rms=%.4f buildings=%zu/%zu "
           "right_angles=%zu worst_deg=%.3g problems=%zu nonmanifold=%zu\n", roof, seed, mt->points, mt->facets,
           mt->truth, mt->rms, mt->buildings_out, mt->buildings_truth, mt->right_count, mt->worst_right,
           mt->check.problem_count, mt->check.nonmanifold_edges);
    psimp_mesh_free(&m);
    psimp_partition_free(&part);
    psimp_planes_free(&planes);
    free(set.segments);
    free(set.facade_likelihood);
    synth_free(&s);
}

/* Problems other than non-manifold edges: those are inherent in 2.5D models where two blocks
 * touch along a vertical line (4 faces on the edge) and are reported, not failed. */
static size_t hard_problems(const psimp_mesh_check_report *r)
{
    return r->problem_count - r->nonmanifold_edges;
}

static void test_lift_on_truth_partitions(void)
{
    static const unsigned roofs[4] = {SYNTH_ROOF_FLAT, SYNTH_ROOF_GABLED, SYNTH_ROOF_HIPPED, SYNTH_ROOF_SHED};
    int k;
    for (k = 0; k < 4; ++k) {
        metrics mt;
        lift_on_truth(roofs[k], 31 + (unsigned long long)k, &mt);
        CHECKM(mt.facets <= 1.5 * (double)mt.truth, "roofs %x: facets %zu > 1.5 x %zu", roofs[k], mt.facets, mt.truth);
        CHECKM(mt.rms <= 2 * 0.05 + 0.05, "roofs %x: rms %.4f", roofs[k], mt.rms);
        CHECKM(mt.buildings_out == mt.buildings_truth, "roofs %x: %zu buildings of %zu", roofs[k], mt.buildings_out,
               mt.buildings_truth);
        CHECKM(mt.right_count > 0 && mt.worst_right <= 1e-4, "roofs %x: right angles off by %.3g deg", roofs[k], mt.worst_right);
        CHECKM(hard_problems(&mt.check) == 0, "roofs %x: %zu mesh problems (first kind %d)", roofs[k],
               mt.check.problem_count, mt.check.problem_count ? mt.check.problems[0].kind : 0);
    }
}

int main(void)
{
    RUN(test_determinism_and_errors);
    RUN(test_stage_callback);
    RUN(test_lift_on_truth_partitions);
    RUN(test_soak_slivers);
    RUN(test_quality_flat);
    RUN(test_quality_gabled);
    RUN(test_quality_hipped);
    RUN(test_quality_shed);
    RUN(test_simplify_on_off);
    return TEST_END();
}
