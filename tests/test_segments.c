/* tests/test_segments.c - 2D segments from planes (>>segments): coverage of the ground truth. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"

/* Fraction of edge e covered by segments within `dist` metres and `angle` degrees of it,
 * measured at 2 cm steps. */
static double edge_coverage(const psimp_segment2 *e, const psimp_segment_set *S, double dist, double angle)
{
    double ex = e->x1 - e->x0, ey = e->y1 - e->y0, len = sqrt(ex * ex + ey * ey), ca = cos(angle * 3.14159265358979 / 180.0);
    size_t steps = (size_t)(len / 0.02) + 1, i, j, hit = 0;
    for (i = 0; i < steps; ++i) {
        double t = ((double)i + 0.5) / (double)steps, px = e->x0 + t * ex, py = e->y0 + t * ey;
        for (j = 0; j < S->count; ++j) {
            const psimp_segment2 *s = &S->segments[j];
            double sx = s->x1 - s->x0, sy = s->y1 - s->y0, sl2 = sx * sx + sy * sy, u, qx, qy;
            if (sl2 <= 0.0) continue;
            if (fabs(sx * ex + sy * ey) < ca * sqrt(sl2) * len) continue;
            u = ((px - s->x0) * sx + (py - s->y0) * sy) / sl2;
            if (u < 0.0) u = 0.0;
            if (u > 1.0) u = 1.0;
            qx = s->x0 + u * sx - px; qy = s->y0 + u * sy - py;
            if (qx * qx + qy * qy <= dist * dist) { hit++; break; }
        }
    }
    return (double)hit / (double)steps;
}

static void run_scene(const synth_options *o, psimp_segment_set *S, synth_scene *s, psimp_planes *P)
{
    psimp_pointcloud c;
    CHECK(synth_make(o, s) == 0);
    c = synth_cloud(s);
    c.labels = NULL;
    CHECK(psimp_planes_detect(&c, NULL, P) == PSIMP_OK);
    CHECK(psimp_segments_extract(&c, P, NULL, S) == PSIMP_OK);
}

/* 1 when a roof hole of the edge's building comes within 0.5 m of it: the data cannot show it. */
static int edge_in_hole(const synth_scene *s, const synth_edge *e)
{
    const synth_building *B = &s->buildings[e->building];
    double u0, v0, u1, v1;
    int h;
    synth_to_frame(B, s, e->seg.x0, e->seg.y0, &u0, &v0);
    synth_to_frame(B, s, e->seg.x1, e->seg.y1, &u1, &v1);
    for (h = 0; h < B->hole_count; ++h) {
        double du = u1 - u0, dv = v1 - v0, l2 = du * du + dv * dv, t, qu, qv;
        t = l2 > 0 ? ((B->holes[h][0] - u0) * du + (B->holes[h][1] - v0) * dv) / l2 : 0.0;
        t = t < 0 ? 0 : t > 1 ? 1 : t;
        qu = u0 + t * du - B->holes[h][0]; qv = v0 + t * dv - B->holes[h][1];
        if (sqrt(qu * qu + qv * qv) < B->holes[h][2] + 0.5) return 1;
    }
    return 0;
}

static void check_coverage(const synth_scene *s, const psimp_segment_set *S, const char *what)
{
    size_t i, bad = 0, n = 0;
    double worst = 1.0, sum = 0.0;
    for (i = 0; i < s->edge_count; ++i) {
        double cov;
        if (edge_in_hole(s, &s->edges[i])) continue;
        cov = edge_coverage(&s->edges[i].seg, S, 0.2, 10.0);
        n++; sum += cov;
        if (cov < worst) worst = cov;
        if (cov < 0.8) {
            const psimp_segment2 *e = &s->edges[i].seg;
            bad++;
            fprintf(stderr, "    %s: edge %zu kind %d (%.2f %.2f)-(%.2f %.2f) len %.2f covered %.0f%%\n", what, i,
                    s->edges[i].kind, e->x0, e->y0, e->x1, e->y1, sqrt((e->x1 - e->x0) * (e->x1 - e->x0) + (e->y1 - e->y0) * (e->y1 - e->y0)), 100 * cov);
        }
    }
    CHECKM(bad == 0, "%s: %zu of %zu edges covered < 80%% (mean %.1f%%, worst %.1f%%)", what, bad, n, 100 * sum / (double)n, 100 * worst);
}

static void test_coverage_scenes(void)
{
    unsigned long long seed;
    for (seed = 1; seed <= 4; ++seed) {
        synth_options o = synth_options_default();
        synth_scene s;
        psimp_planes P;
        psimp_segment_set S;
        char what[64];
        size_t i, nprov[4] = {0, 0, 0, 0};
        o.seed = seed; o.building_count = 6; o.max_levels = 3;
        o.offset_x = 548875.0; o.offset_y = 4176972.0;
        if (seed == 2) { o.density = 20.0; o.sigma = 0.03; }
        if (seed == 3) { o.density = 6.0; o.rotate = 0; o.wall_density = 0.0; }
        if (seed == 4) { o.wall_density = 0.0; o.hole_fraction = 0.0; o.sigma = 0.08; }
        run_scene(&o, &S, &s, &P);
        sprintf(what, "seed %llu", seed);
        check_coverage(&s, &S, what);
        for (i = 0; i < S.count; ++i) {
            CHECK(S.provenance[i] >= 0 && S.provenance[i] <= 3);
            if (S.provenance[i] >= 0 && S.provenance[i] <= 3) nprov[S.provenance[i]]++;
            CHECK(S.facade_likelihood[i] >= 0.0 && S.facade_likelihood[i] <= 1.0);
            CHECK(S.planes[2 * i] == PSIMP_NONE || S.planes[2 * i] < P.plane_count);
        }
        CHECK(nprov[PSIMP_SEGMENT_BOUNDARY] > 0 && nprov[PSIMP_SEGMENT_INTERSECTION] > 0);
        if (o.wall_density > 0) CHECK(nprov[PSIMP_SEGMENT_FACADE] > 0);
        printf("  %s: %zu points, %zu planes, %zu segments (%zu intersection, %zu facade, %zu boundary)\n", what,
               s.point_count, P.plane_count, S.count, nprov[0], nprov[1], nprov[2]);
        psimp_segment_set_free(&S);
        psimp_segment_set_free(&S);
        psimp_planes_free(&P);
        synth_free(&s);
    }
}

/* a flat roof over the ground, no walls: only outlines can give the footprint */
static void test_flat_airborne(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_planes P;
    psimp_segment_set S;
    size_t i, nb = 0;
    o.seed = 21; o.building_count = 4; o.roof_mask = SYNTH_ROOF_FLAT; o.max_levels = 1; o.shape_mask = SYNTH_SHAPE_RECT;
    o.wall_density = 0.0; o.hole_fraction = 0.0; o.outlier_fraction = 0.0;
    run_scene(&o, &S, &s, &P);
    check_coverage(&s, &S, "flat");
    for (i = 0; i < S.count; ++i) {
        CHECK(S.provenance[i] == PSIMP_SEGMENT_BOUNDARY);
        if (S.provenance[i] == PSIMP_SEGMENT_BOUNDARY && S.facade_likelihood[i] > 0.6) nb++;
    }
    CHECK(nb >= 16); /* 4 outlines of roofs and 4 of the ground around them, all steps */
    psimp_segment_set_free(&S);
    psimp_planes_free(&P);
    synth_free(&s);
}

/* dense photogrammetry-like sampling: the same call, no tuning (defaults follow the spacing) */
static void test_dense(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_planes P;
    psimp_segment_set S;
    o.seed = 31; o.building_count = 2; o.cell = 32.0; o.density = 120.0; o.sigma = 0.015;
    o.wall_density = 30.0; o.max_levels = 2;
    run_scene(&o, &S, &s, &P);
    CHECKM(P.spacing < 0.12 && P.noise < 0.03, "spacing %.3f noise %.4f", P.spacing, P.noise);
    check_coverage(&s, &S, "dense");
    psimp_segment_set_free(&S);
    psimp_planes_free(&P);
    synth_free(&s);
}

static void test_determinism_and_footprints(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_planes P;
    psimp_segment_set A, B;
    psimp_segment_options so = psimp_segment_options_default();
    psimp_segment2 fp[2] = {{1.0, 2.0, 3.0, 4.0}, {548875.5, 4176972.5, 548880.0, 4176972.5}};
    o.seed = 13; o.building_count = 2;
    CHECK(synth_make(&o, &s) == 0);
    c = synth_cloud(&s);
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
    CHECK(psimp_segments_extract(&c, &P, NULL, &A) == PSIMP_OK);
    so.footprints = fp; so.footprint_count = 2;
    CHECK(psimp_segments_extract(&c, &P, &so, &B) == PSIMP_OK);
    CHECK(B.count == A.count + 2);
    CHECK(A.count > 0 && memcmp(A.segments, B.segments, A.count * sizeof(psimp_segment2)) == 0);
    CHECK(memcmp(A.facade_likelihood, B.facade_likelihood, A.count * sizeof(double)) == 0);
    CHECK(memcmp(A.provenance, B.provenance, A.count * sizeof(int)) == 0);
    CHECK(memcmp(A.planes, B.planes, A.count * 2 * sizeof(psimp_index)) == 0);
    CHECK(B.count == A.count + 2 && B.provenance[A.count] == PSIMP_SEGMENT_FOOTPRINT && B.facade_likelihood[A.count + 1] == 1.0);
    CHECK(B.count == A.count + 2 && B.segments[A.count + 1].x0 == 548875.5 && B.segments[A.count + 1].y1 == 4176972.5);
    CHECK(B.count == A.count + 2 && B.planes[2 * A.count] == PSIMP_NONE);
    psimp_segment_set_free(&A);
    psimp_segment_set_free(&B);
    psimp_planes_free(&P);
    synth_free(&s);
}

static int cancel_now(void *user, const char *stage, double f) { (void)user; (void)stage; (void)f; return 1; }

static void test_faults_and_cancel(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_planes P;
    psimp_segment_set S;
    psimp_segment_options so = psimp_segment_options_default();
    psimp_segment2 fp = {0, 0, 1, 1};
    psimp_result r;
    o.seed = 3; o.building_count = 1; o.density = 3.0; o.cell = 31.0;
    CHECK(synth_make(&o, &s) == 0);
    c = synth_cloud(&s);
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
    so.footprints = &fp; so.footprint_count = 1;
    FAULT_INJECT(r, (r = psimp_segments_extract(&c, &P, &so, &S), psimp_segment_set_free(&S)));
    so.progress = cancel_now;
    CHECK(psimp_segments_extract(&c, &P, &so, &S) == PSIMP_ERR_CANCELLED && S.count == 0 && S.segments == NULL);
    psimp_segment_set_free(&S);
    psimp_planes_free(&P);
    synth_free(&s);
}

static void test_degenerate(void)
{
    double xyz[3 * 300];
    psimp_pointcloud c;
    psimp_planes P, bad;
    psimp_segment_set S;
    size_t i, t;
    memset(&c, 0, sizeof c);
    c.xyz = xyz;
    for (t = 0; t < 6; ++t) {
        c.count = t == 0 ? 0 : t == 1 ? 1 : 300;
        for (i = 0; i < 300; ++i) {
            double a = (double)(i % 20), b = (double)(i / 20);
            xyz[3 * i] = 548875.0 + (t == 2 ? 0.1 * (double)i : t == 3 ? 1.0 : a);
            xyz[3 * i + 1] = 4176972.0 + (t == 2 ? 0.1 * (double)i : t == 3 ? 1.0 : t == 5 ? 0.0 : b);
            xyz[3 * i + 2] = t == 4 ? 5.0 : t == 5 ? b : 1.0; /* 4: flat square, 5: a wall */
        }
        CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
        CHECK(psimp_segments_extract(&c, &P, NULL, &S) == PSIMP_OK);
        for (i = 0; i < S.count; ++i) CHECK(psimp__isfinite(S.segments[i].x0) && psimp__isfinite(S.segments[i].y1));
        /* a lone flat square is all data extent: its outline is where the scan ends, not an edge */
        if (t == 4) CHECKM(S.count == 0, "flat square: %zu segments", S.count);
        if (t == 5) CHECK(S.count == 1 && S.provenance[0] == PSIMP_SEGMENT_FACADE);
        psimp_segment_set_free(&S);
        psimp_planes_free(&P);
    }
    c.count = 300;
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
    CHECK(psimp_segments_extract(NULL, &P, NULL, &S) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_segments_extract(&c, NULL, NULL, &S) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_segments_extract(&c, &P, NULL, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    bad = P; bad.point_count = 3;
    CHECK(psimp_segments_extract(&c, &bad, NULL, &S) == PSIMP_ERR_INVALID_ARGUMENT && S.count == 0);
    if (P.plane_count) {
        int32_t keep = P.labels[0];
        P.labels[0] = (int32_t)P.plane_count; /* a label out of range */
        CHECK(psimp_segments_extract(&c, &P, NULL, &S) == PSIMP_ERR_INVALID_ARGUMENT && S.segments == NULL);
        P.labels[0] = keep;
    }
    xyz[5] = NAN;
    CHECK(psimp_segments_extract(&c, &P, NULL, &S) == PSIMP_ERR_NONFINITE);
    psimp_segment_set_free(&S);
    psimp_planes_free(&P);
}

/* The scan border gives no segments; regularized directions are exactly parallel/orthogonal
 * within a building; no_regularize keeps the raw directions. */
static void test_extent_and_regularize(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_planes P;
    psimp_segment_set S, raw;
    psimp_segment_options so = psimp_segment_options_default();
    double box[4] = {1e300, 1e300, -1e300, -1e300};
    size_t i, j, border = 0, longs = 0, paired = 0, raw_paired = 0, raw_longs = 0;
    o.seed = 5; o.building_count = 4;
    CHECK(synth_make(&o, &s) == 0);
    c = synth_cloud(&s);
    for (i = 0; i < c.count; ++i) {
        double x = c.xyz[3 * i], y = c.xyz[3 * i + 1];
        if (x < box[0]) box[0] = x;
        if (y < box[1]) box[1] = y;
        if (x > box[2]) box[2] = x;
        if (y > box[3]) box[3] = y;
    }
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
    CHECK(psimp_segments_extract(&c, &P, NULL, &S) == PSIMP_OK);
    so.no_regularize = 1;
    CHECK(psimp_segments_extract(&c, &P, &so, &raw) == PSIMP_OK);
    CHECK(S.count > 0 && S.count < raw.count);
    for (i = 0; i < S.count; ++i) {
        const psimp_segment2 *g = &S.segments[i];
        double mx = 0.5 * (g->x0 + g->x1), my = 0.5 * (g->y0 + g->y1);
        if (mx - box[0] < 1.0 || box[2] - mx < 1.0 || my - box[1] < 1.0 || box[3] - my < 1.0) border++;
    }
    CHECKM(border == 0, "%zu segments along the data extent", border);
    for (j = 0; j < 2; ++j) {
        const psimp_segment_set *T = j ? &raw : &S;
        for (i = 0; i < T->count; ++i) {
            const psimp_segment2 *a = &T->segments[i];
            size_t k, found = 0;
            if (hypot(a->x1 - a->x0, a->y1 - a->y0) < 4.0) continue;
            for (k = 0; k < T->count && !found; ++k) {
                const psimp_segment2 *b = &T->segments[k];
                double cr, dt;
                if (k == i || hypot(b->x1 - b->x0, b->y1 - b->y0) < 4.0) continue;
                cr = (a->x1 - a->x0) * (b->y1 - b->y0) - (a->y1 - a->y0) * (b->x1 - b->x0);
                dt = (a->x1 - a->x0) * (b->x1 - b->x0) + (a->y1 - a->y0) * (b->y1 - b->y0);
                /* parallel or orthogonal within 1e-6 degrees */
                if (fabs(cr) < 1.8e-8 * fabs(dt) || fabs(dt) < 1.8e-8 * fabs(cr)) found = 1;
            }
            if (j) { raw_longs++; raw_paired += found; } else { longs++; paired += found; }
        }
    }
    CHECKM(longs > 0 && paired >= longs * 9 / 10, "%zu of %zu long segments exactly parallel/orthogonal to another", paired, longs);
    CHECKM(raw_paired < raw_longs / 2, "raw: %zu of %zu", raw_paired, raw_longs);
    psimp_segment_set_free(&S);
    psimp_segment_set_free(&raw);
    psimp_planes_free(&P);
    synth_free(&s);
}

static double crown_rand(unsigned long long *s)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(*s >> 11) / 9007199254740992.0;
}
/* Number of gable ends, of the roof halves of a 10 x 7 m gable house turned by `deg`, that no
 * segment follows over half of their part outside a tree crown of radius cr centred at (cs, ct)
 * in the house's frame (s along the ridge, t across). The crown's points replace the roof's and
 * the ground's there; planes come from the roof's points alone (the pipeline's building points:
 * crowns and ground are not), then label every point. *checked: visible ends looked at. */
static int crown_missing_ends(double deg, double cs, double ct, double cr, int *checked)
{
    const double sp = 0.35, ox = 548875.0, oy = 4176972.0, pi = 3.14159265358979;
    double ang = deg * pi / 180.0, ca = cos(ang), sa = sin(ang), ex = ca * cs - sa * ct, ey = sa * cs + ca * ct, x, y;
    double *xyz = (double *)malloc(3 * 2 * 8464 * sizeof(double)), *gnd = xyz + 3 * 8464;
    psimp_index *idx = (psimp_index *)malloc(8464 * sizeof(psimp_index));
    size_t *cnt = NULL, n = 0, ng = 0, i;
    double *mt = NULL;
    unsigned long long seed = 7;
    psimp_pointcloud c;
    psimp_planes P;
    psimp_segment_set S;
    psimp_segment_options so = psimp_segment_options_default();
    int miss = 0, end, k;
    psimp_index h;
    memset(&S, 0, sizeof S);
    memset(&P, 0, sizeof P);
    CHECK(xyz != NULL && idx != NULL);
    if (!xyz || !idx) { free(xyz); free(idx); return 0; }
    for (y = -16.0; y < 15.99; y += sp)
        for (x = -16.0; x < 15.99; x += sp) {
            double px = x + 0.2 * sp * (crown_rand(&seed) - 0.5), py = y + 0.2 * sp * (crown_rand(&seed) - 0.5);
            double s = ca * px + sa * py, t = -sa * px + ca * py, z = 0.02 * (crown_rand(&seed) - 0.5);
            int roof = fabs(s) <= 5.0 && fabs(t) <= 3.5; /* the ground after the building points */
            double *q;
            if (roof) z = 8.0 - 0.5 * fabs(t) + 0.02 * (crown_rand(&seed) - 0.5);
            if ((px - ex) * (px - ex) + (py - ey) * (py - ey) < cr * cr) { z = 9.0 + 2.5 * crown_rand(&seed); roof = 0; }
            if (n + ng >= 8464) continue;
            q = roof ? xyz + 3 * n++ : gnd + 3 * ng++;
            q[0] = ox + px; q[1] = oy + py; q[2] = z;
        }
    memmove(xyz + 3 * n, gnd, 3 * ng * sizeof(double));
    memset(&c, 0, sizeof c);
    c.xyz = xyz;
    c.count = n;
    for (i = 0; i < n; ++i) idx[i] = (psimp_index)i;
    so.data_edges = 1;
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
    CHECK(psimp_planes_expand(&P, idx, n + ng) == PSIMP_OK);
    c.count = n + ng;
    CHECK(psimp_segments_extract(&c, &P, &so, &S) == PSIMP_OK);
    if (P.plane_count) {
        cnt = (size_t *)calloc(P.plane_count, sizeof *cnt);
        mt = (double *)calloc(P.plane_count, sizeof *mt);
    }
    for (i = 0; cnt && mt && i < n; ++i)
        if (P.labels[i] >= 0) {
            cnt[P.labels[i]]++;
            mt[P.labels[i]] += -sa * (xyz[3 * i] - ox) + ca * (xyz[3 * i + 1] - oy);
        }
    for (h = 0; cnt && mt && h < P.plane_count; ++h) {
        double sg = mt[h] > 0.0 ? 1.0 : -1.0;
        if (cnt[h] < 100) continue; /* a plane in the crown */
        for (end = -1; end <= 1; end += 2) {
            int vis = 0, hit = 0;
            for (k = 0; k < 20; ++k) {
                double tt = sg * 3.5 * (k + 0.5) / 20.0, qx = ca * 5.0 * end - sa * tt, qy = sa * 5.0 * end + ca * tt;
                if ((qx - ex) * (qx - ex) + (qy - ey) * (qy - ey) < (cr + 0.5) * (cr + 0.5)) continue;
                vis++;
                for (i = 0; i < S.count; ++i) {
                    const psimp_segment2 *g = &S.segments[i];
                    double dx = g->x1 - g->x0, dy = g->y1 - g->y0, l2 = dx * dx + dy * dy, u, rx, ry;
                    if (l2 <= 0.0 || fabs(-sa * dx + ca * dy) < cos(15.0 * pi / 180.0) * sqrt(l2)) continue;
                    u = ((qx + ox - g->x0) * dx + (qy + oy - g->y0) * dy) / l2;
                    u = u < 0.0 ? 0.0 : u > 1.0 ? 1.0 : u;
                    rx = g->x0 + u * dx - ox - qx; ry = g->y0 + u * dy - oy - qy;
                    if (rx * rx + ry * ry < 0.36) { hit++; break; }
                }
            }
            if (vis < 6) continue; /* mostly under the crown */
            ++*checked;
            if (2 * hit < vis) {
                miss++;
                printf("  turned %.0f, crown at (%.2f, %.2f) r %.0f: the end at s %+d of the half at t %+.0f, %d of %d\n", deg,
                       cs, ct, cr, 5 * end, sg, hit, vis);
            }
        }
    }
    free(cnt);
    free(mt);
    psimp_segment_set_free(&S);
    psimp_planes_free(&P);
    free(xyz);
    free(idx);
    return miss;
}
/* Crowns overhanging a gable house's end: the crown bites a roof half's points at its gable, the
 * end's tracing (a few cells across the half) gets a chord leaning off across the half, and
 * the end's refit, following the points' edge across the half, turned away from that chord:
 * the end was dropped as a corner cut and the half, open on that side, ran out (a roof half
 * of the generated town went to the ground). The end is kept when the refit runs across the
 * half. */
static void test_crown_gable_ends(void)
{
    double deg, cs, ct, cr;
    int houses = 0, bad = 0, checked = 0;
    for (deg = 5.0; deg < 90.0; deg += 10.0)
        for (cs = -7.5; cs <= -4.99; cs += 1.25)
            for (ct = -3.5; ct <= 3.51; ct += 1.75)
                for (cr = 2.0; cr <= 3.0; cr += 1.0) {
                    bad += crown_missing_ends(deg, cs, ct, cr, &checked) > 0;
                    houses++;
                }
    printf("  %d of %d houses with a visible gable end lost (%d ends looked at)\n", bad, houses, checked);
    CHECK(checked > 3 * houses);
    CHECKM(30 * bad <= houses, "%d of %d houses lost a gable end", bad, houses);
}

int main(void)
{
    RUN(test_coverage_scenes);
    RUN(test_flat_airborne);
    RUN(test_dense);
    RUN(test_determinism_and_footprints);
    RUN(test_faults_and_cancel);
    RUN(test_degenerate);
    RUN(test_extent_and_regularize);
    RUN(test_crown_gable_ends);
    return TEST_END();
}
