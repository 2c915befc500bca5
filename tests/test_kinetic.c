/* tests/test_kinetic.c - the kinetic partition (paper 5): known answers, degenerate families,
 * random sets checked by psimp_partition_check, grid against all-pairs reference, determinism,
 * NaN rejection, cancellation, fault injection. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"

static psimp_segment2 seg(double x0, double y0, double x1, double y1)
{
    psimp_segment2 s;
    s.x0 = x0; s.y0 = y0; s.x1 = x1; s.y1 = y1;
    return s;
}

static long test_sets; /* random sets built and checked */

/* Builds (grid_max 0: the public function) and validates; returns the face count or -1. */
static long build_check_g(const psimp_segment2 *s, size_t n, const psimp_kinetic_options *o, psimp_partition *keep,
                          const char *what, size_t grid_max)
{
    psimp_partition p;
    psimp_diag d;
    psimp_result r;
    long faces;
    memset(&d, 0, sizeof(d));
    r = grid_max ? psimp__kin_partition(s, n, o, &p, &d, grid_max) : psimp_kinetic_partition(s, n, o, &p, &d);
    CHECKM(r == PSIMP_OK, "%s: kinetic returned %d (%s)", what, (int)r, psimp_result_string(r));
    if (r != PSIMP_OK) return -1;
    r = psimp_partition_check(&p, 0.0, &d);
    CHECKM(r == PSIMP_OK, "%s (n=%lu): check failed: %s", what, (unsigned long)n, d.message);
    faces = r == PSIMP_OK ? (long)p.face_count : -1;
    test_sets++;
    if (keep && faces >= 0) *keep = p;
    else psimp_partition_free(&p);
    return faces;
}
static long build_check(const psimp_segment2 *s, size_t n, const psimp_kinetic_options *o, psimp_partition *keep,
                        const char *what)
{
    return build_check_g(s, n, o, keep, what, 0);
}

static int same_partition(const psimp_partition *a, const psimp_partition *b)
{
    if (a->line_count != b->line_count || a->vertex_count != b->vertex_count || a->halfedge_count != b->halfedge_count ||
        a->face_count != b->face_count || a->segment_count != b->segment_count ||
        a->line_segment_count != b->line_segment_count)
        return 0;
    if (memcmp(&a->frame, &b->frame, sizeof(a->frame)) || memcmp(a->box, b->box, sizeof(a->box))) return 0;
    if (a->line_count && memcmp(a->lines, b->lines, a->line_count * sizeof(*a->lines))) return 0;
    if (a->vertex_count && memcmp(a->vertices, b->vertices, a->vertex_count * sizeof(*a->vertices))) return 0;
    if (a->halfedge_count && memcmp(a->halfedges, b->halfedges, a->halfedge_count * sizeof(*a->halfedges))) return 0;
    if (a->face_count && memcmp(a->faces, b->faces, a->face_count * sizeof(*a->faces))) return 0;
    if (a->segment_count && memcmp(a->segments, b->segments, a->segment_count * sizeof(*a->segments))) return 0;
    if (a->line_segment_count && memcmp(a->line_segments, b->line_segments, a->line_segment_count * sizeof(psimp_index)))
        return 0;
    return 1;
}

/* Index of the vertex at world (x, y) within tol, or -1. */
static long find_vertex(const psimp_partition *p, double x, double y, double tol)
{
    size_t i;
    for (i = 0; i < p->vertex_count; ++i) {
        psimp_vec2 v = psimp_partition_vertex_world(p, (psimp_index)i);
        if (fabs(v.x - x) <= tol && fabs(v.y - y) <= tol) return (long)i;
    }
    return -1;
}
/* Number of half-edges leaving vertex v. */
static long degree(const psimp_partition *p, long v)
{
    size_t i;
    long d = 0;
    for (i = 0; i < p->halfedge_count; ++i) d += p->halfedges[i].origin == (psimp_index)v;
    return d;
}
/* Smallest world y over the vertices of half-edges on line l. */
static double line_min_y(const psimp_partition *p, psimp_index l)
{
    size_t i;
    double m = 1e300;
    for (i = 0; i < p->halfedge_count; ++i)
        if (p->halfedges[i].line == l) {
            psimp_vec2 v = psimp_partition_vertex_world(p, p->halfedges[i].origin);
            if (v.y < m) m = v.y;
        }
    return m;
}

/* ---- known answers ------------------------------------------------------------------------ */

static void test_two_crossing(void)
{
    psimp_segment2 s[2];
    psimp_partition p;
    s[0] = seg(0, 0, 10, 8);
    s[1] = seg(0, 9, 10, 1);
    CHECK(build_check(s, 2, NULL, &p, "two crossing") == 4);
    CHECK(p.line_count == 6 && p.vertex_count == 9);
    CHECK(p.lines[0].is_boundary && p.lines[3].is_boundary && !p.lines[4].is_boundary);
    CHECK(p.lines[4].segment_count == 1 && p.line_segments[p.lines[4].segment_first] == 0);
    CHECK(p.lines[0].segment_count == 0 && p.lines[0].fidelity[5] == 0.0);
    CHECK(fabs(p.lines[4].fidelity[5] - 1.0) < 1e-15);
    CHECK(find_vertex(&p, 5.625, 4.5, 1e-9) >= 0);
    CHECK(p.segment_count == 2 && p.segments[1].x0 == 0 && p.segments[1].y0 == 9);
    /* line 4 oriented along segment 0: direction (b, -a) points to +x +y */
    CHECK(p.lines[4].line.b > 0 && -p.lines[4].line.a > 0);
    psimp_partition_free(&p);
}

static void test_empty_and_one(void)
{
    psimp_segment2 s[1];
    psimp_partition p;
    CHECK(build_check(NULL, 0, NULL, &p, "empty") == 1);
    CHECK(p.vertex_count == 4 && p.line_count == 4);
    psimp_partition_free(&p);
    s[0] = seg(1, 2, 5, 3);
    CHECK(build_check(s, 1, NULL, NULL, "one") == 2);
}

static void test_short_stopped_by_long(void)
{
    psimp_segment2 s[2];
    psimp_partition p;
    s[0] = seg(0, 0, 10, 0);
    s[1] = seg(5, 1, 5, 2);
    CHECK(build_check(s, 2, NULL, &p, "short stopped") == 3);
    /* the short one reaches the long line and stops there: its lowest vertex is at y = 0 */
    CHECK(fabs(line_min_y(&p, 5) - 0.0) < 1e-9);
    CHECK(degree(&p, find_vertex(&p, 5, 0, 1e-9)) == 3); /* T-junction */
    psimp_partition_free(&p);
}

static void test_crossings_k1(void)
{
    psimp_segment2 s[3];
    psimp_kinetic_options o = psimp_kinetic_options_default();
    psimp_partition p;
    s[0] = seg(0, 0, 10, 0);
    s[1] = seg(0, -2, 10, -2);
    s[2] = seg(5, 1, 5, 2);
    CHECK(build_check(s, 3, &o, &p, "K=0") == 4);
    CHECK(fabs(line_min_y(&p, 6) - 0.0) < 1e-9);
    psimp_partition_free(&p);
    o.crossings = 1;
    CHECK(build_check(s, 3, &o, &p, "K=1") == 5);
    CHECK(fabs(line_min_y(&p, 6) + 2.0) < 1e-9); /* crossed y = 0, stopped at y = -2 */
    psimp_partition_free(&p);
}

/* Paper's third rule: a blocked end still crosses when its next intersection is near enough. */
static void test_third_rule(void)
{
    psimp_segment2 s[3];
    psimp_kinetic_options o = psimp_kinetic_options_default();
    psimp_partition p;
    double sp[3] = {1.0, 1.0, 1.0};
    s[0] = seg(0, 0, 10, 0);
    s[1] = seg(0, -0.3, 10, -0.3);
    s[2] = seg(5, 1, 5, 2);
    CHECK(build_check(s, 3, &o, &p, "rule off") == 4);
    CHECK(fabs(line_min_y(&p, 6) - 0.0) < 1e-9);
    psimp_partition_free(&p);
    o.crossing_time_threshold = 0.4; /* B is 0.3 beyond A: cross A; the box is 0.5 beyond B: stop */
    CHECK(build_check(s, 3, &o, &p, "rule on") == 5);
    CHECK(fabs(line_min_y(&p, 6) + 0.3) < 1e-9);
    psimp_partition_free(&p);
    o.crossing_time_threshold = 0.2; /* too small: stops at A again */
    CHECK(build_check(s, 3, &o, &p, "rule small") == 4);
    psimp_partition_free(&p);
    /* speeds decide who arrives last at X = (6, 0): A's end needs 2, C's end 1 */
    o.crossing_time_threshold = 0.0;
    s[0] = seg(0, 0, 4, 0);
    s[1] = seg(6, 1, 6, 3);
    CHECK(build_check(s, 2, &o, &p, "equal speeds") == 3);
    CHECK(line_min_y(&p, 5) < -0.1); /* C came first and passed */
    psimp_partition_free(&p);
    sp[0] = 4.0; /* A now needs 0.5: C arrives last and stops */
    o.speeds = sp;
    CHECK(build_check(s, 2, &o, &p, "fast A") == 3);
    CHECK(fabs(line_min_y(&p, 5) - 0.0) < 1e-9);
    psimp_partition_free(&p);
}

static void test_collinear_pieces(void)
{
    psimp_segment2 s[4];
    psimp_partition p;
    psimp_diag d;
    /* two disjoint pieces of one line and a vertical between them */
    s[0] = seg(0, 0, 2, 0);
    s[1] = seg(5, 0, 8, 0);
    s[2] = seg(3, -5, 3, 5);
    CHECK(build_check(s, 3, NULL, &p, "pieces + vertical") == 4);
    CHECK(p.line_count == 6);
    CHECK(p.lines[4].segment_count == 2);
    CHECK(p.line_segments[p.lines[4].segment_first] == 0 && p.line_segments[p.lines[4].segment_first + 1] == 1);
    psimp_partition_free(&p);
    /* the two pieces alone join: one covered line, no vertex between them */
    CHECK(build_check(s, 2, NULL, &p, "pieces join") == 2);
    CHECK(p.line_count == 5 && p.vertex_count == 6);
    psimp_partition_free(&p);
    /* overlapping and duplicated collinear pieces unite */
    s[0] = seg(0, 0, 4, 0);
    s[1] = seg(2, 0, 6, 0);
    s[2] = seg(6, 0, 0, 0);
    s[3] = seg(1, 1, 1, 1); /* zero length: skipped */
    memset(&d, 0, sizeof(d));
    CHECK(psimp_kinetic_partition(s, 4, NULL, &p, &d) == PSIMP_OK);
    CHECK(psimp_partition_check(&p, 0.0, NULL) == PSIMP_OK);
    CHECK(p.line_count == 5 && p.face_count == 2 && d.skipped == 1);
    CHECK(p.lines[4].segment_count == 3 && p.line_segment_count == 3 && p.segment_count == 4);
    psimp_partition_free(&p);
    /* three segments, two of them collinear, the third crossing the gap and a piece */
    s[0] = seg(0, 0, 4, 0);
    s[1] = seg(6, 0, 10, 0);
    s[2] = seg(5, -3, 2, 3);
    CHECK(build_check(s, 3, NULL, NULL, "three, two collinear") > 0);
}

static void test_star(void)
{
    psimp_segment2 s[20];
    psimp_partition p;
    int k, n;
    for (n = 4; n <= 20; ++n) {
        long v;
        for (k = 0; k < n; ++k) {
            double a = 6.283185307179586 * k / n + 0.1;
            s[k] = seg(3, 4, 3 + 5 * cos(a), 4 + 5 * sin(a)); /* rays from one point */
        }
        CHECK(build_check(s, (size_t)n, NULL, &p, "star") > 0);
        v = find_vertex(&p, 3, 4, 1e-9);
        /* one vertex; at this L-junction of n rays the first end (index order) passes the centre */
        CHECKM(v >= 0 && degree(&p, v) >= n && degree(&p, v) <= n + 1, "star of %d: centre degree %ld", n,
               v >= 0 ? degree(&p, v) : -1);
        psimp_partition_free(&p);
    }
}

static void test_nan_and_arguments(void)
{
    psimp_segment2 s[20];
    psimp_partition p;
    psimp_diag d;
    psimp_kinetic_options o = psimp_kinetic_options_default();
    double sp[2] = {1.0, 0.0};
    int i;
    for (i = 0; i < 20; ++i) s[i] = seg(i, 0, i, 1);
    s[17].y1 = NAN;
    memset(&d, 0, sizeof(d));
    CHECK(psimp_kinetic_partition(s, 20, NULL, &p, &d) == PSIMP_ERR_NONFINITE);
    CHECK(strcmp(d.message, "segment 17 has a NaN or infinite coordinate") == 0);
    CHECK(d.byte_offset == 17 && d.line == 18);
    CHECK(p.lines == NULL && p.face_count == 0);
    s[17].y1 = 1.0; s[3].x0 = INFINITY;
    CHECK(psimp_kinetic_partition(s, 20, NULL, &p, &d) == PSIMP_ERR_NONFINITE && d.byte_offset == 3);
    CHECK(psimp_kinetic_partition(NULL, 3, NULL, &p, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_kinetic_partition(s, 2, NULL, NULL, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    o.crossings = -1;
    CHECK(psimp_kinetic_partition(s + 10, 2, &o, &p, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    o.crossings = 0; o.speeds = sp;
    CHECK(psimp_kinetic_partition(s + 10, 2, &o, &p, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    o.speeds = NULL; o.box_margin = -1.0;
    CHECK(psimp_kinetic_partition(s + 10, 2, &o, &p, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    psimp_partition_free(&p);
}

static int cancel_now(void *user, const char *stage, double f)
{
    (void)f;
    ++*(int *)user;
    return strcmp(stage, "kinetic") == 0;
}
static void test_cancel(void)
{
    psimp_segment2 s[3];
    psimp_partition p;
    psimp_kinetic_options o = psimp_kinetic_options_default();
    int calls = 0;
    s[0] = seg(0, 0, 1, 1); s[1] = seg(0, 1, 1, 0); s[2] = seg(0.5, 0, 0.5, 1);
    o.progress = cancel_now; o.progress_user = &calls;
    CHECK(psimp_kinetic_partition(s, 3, &o, &p, NULL) == PSIMP_ERR_CANCELLED);
    CHECK(calls >= 1 && p.vertices == NULL);
}

/* ---- random families ------------------------------------------------------------------------ */

enum { FAM_UNIFORM, FAM_GRID, FAM_AXIS, FAM_ZERO_DUP, FAM_PARALLEL, FAM_STAR, FAM_COLLINEAR, FAM_COUNT, FAM_SHORT };

static size_t make_family(int fam, psimp_segment2 *s, size_t n, double ox, double oy, double sc)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        double x0, y0, x1, y1;
        switch (fam) {
        case FAM_GRID: /* small integers: T, L, X junctions, overlaps, duplicates, stars */
            x0 = (double)(int)test_range(0, 7); y0 = (double)(int)test_range(0, 7);
            x1 = (double)(int)test_range(0, 7); y1 = (double)(int)test_range(0, 7);
            break;
        case FAM_AXIS: /* building-like: axis-aligned, snapped to 0.5 */
            x0 = 0.5 * (int)test_range(0, 40); y0 = 0.5 * (int)test_range(0, 40);
            if (test_uniform() < 0.5) { x1 = x0 + 0.5 * (int)test_range(1, 20); y1 = y0; }
            else { x1 = x0; y1 = y0 + 0.5 * (int)test_range(1, 20); }
            break;
        case FAM_ZERO_DUP:
            if (i > 0 && test_uniform() < 0.3) { s[i] = s[(size_t)test_range(0, (double)i)]; continue; }
            x0 = test_range(0, 10); y0 = test_range(0, 10);
            if (test_uniform() < 0.3) { x1 = x0; y1 = y0; }
            else { x1 = test_range(0, 10); y1 = test_range(0, 10); }
            break;
        case FAM_PARALLEL:
            x0 = test_range(0, 10); y0 = test_range(0, 10);
            x1 = x0 + 3.0 * test_range(0.1, 2); y1 = y0 + 1.0 * (x1 - x0) / 3.0 * 0.0 + (x1 - x0) * 0.5;
            break;
        case FAM_STAR: { /* exactly concurrent: through one of two centres (dyadic offsets), and rays */
            double dx = (int)test_range(-64, 65) / 16.0, dy = (int)test_range(-64, 65) / 16.0, f = (int)test_range(1, 4) / 2.0;
            double cx = test_uniform() < 0.5 ? 2.0 : 5.5;
            if (dx == 0 && dy == 0) dx = 1;
            x0 = cx + dx; y0 = 3.0 + dy;
            if (test_uniform() < 0.5) { x1 = cx; y1 = 3.0; }
            else { x1 = cx - f * dx; y1 = 3.0 - f * dy; }
            break;
        }
        case FAM_COLLINEAR: /* pieces on a few lines, some touching, some overlapping */
            if (test_uniform() < 0.5) { y0 = y1 = (double)(int)test_range(0, 3); x0 = (int)test_range(0, 10); x1 = x0 + (int)test_range(1, 4); }
            else { x0 = x1 = (double)(int)test_range(0, 3) * 1.5 + 0.25; y0 = (int)test_range(-2, 6); y1 = y0 + (int)test_range(1, 4); }
            break;
        case FAM_SHORT: { /* random directions, lengths 0.05 to 1 in a 10 x 10 square */
            double a = test_range(0, 6.283185307179586), l = test_range(0.05, 1.0);
            x0 = test_range(0, 10); y0 = test_range(0, 10); x1 = x0 + l * cos(a); y1 = y0 + l * sin(a);
            break;
        }
        default:
            x0 = test_range(0, 10); y0 = test_range(0, 10); x1 = test_range(0, 10); y1 = test_range(0, 10);
            break;
        }
        s[i] = seg(ox + sc * x0, oy + sc * y0, ox + sc * x1, oy + sc * y1);
    }
    return n;
}

static void random_options(psimp_kinetic_options *o, double *speeds, size_t n)
{
    size_t i;
    static const int ks[6] = {0, 0, 1, 2, 3, 10};
    *o = psimp_kinetic_options_default();
    o->crossings = ks[(int)test_range(0, 6)];
    if (test_uniform() < 0.2) o->crossing_time_threshold = test_range(0.0, 2.0);
    if (test_uniform() < 0.2) {
        for (i = 0; i < n; ++i) speeds[i] = test_range(0.2, 3.0);
        o->speeds = speeds;
    }
    if (test_uniform() < 0.1) o->box_margin = 1e-13; /* segments on the box boundary */
}

static void test_random_small(void)
{
    psimp_segment2 s[40];
    double speeds[40];
    psimp_kinetic_options o;
    int it;
    test_seed(1234);
    for (it = 0; it < 9800; ++it) {
        int fam = it % FAM_COUNT;
        size_t n = 1 + (size_t)test_range(0, it % 5 == 0 ? 40 : 12);
        double ox = 0, oy = 0;
        char what[64];
        psimp_partition a, b;
        long fa, fb;
        if (it % 7 == 3) { ox = 548875.0; oy = 4176972.0; }
        make_family(fam, s, n, ox, oy, 1.0);
        random_options(&o, speeds, n);
        sprintf(what, "random it=%d fam=%d K=%d", it, fam, o.crossings);
        fa = build_check(s, n, &o, &a, what);
        if (fa < 0) continue;
        if (it % 4 == 0) { /* the grid must give exactly the all-pairs answer */
            fb = build_check_g(s, n, &o, &b, what, 1);
            CHECKM(fb == fa && same_partition(&a, &b), "%s: grid and all-pairs differ (%ld vs %ld faces)", what, fa, fb);
            if (fb >= 0) psimp_partition_free(&b);
        }
        psimp_partition_free(&a);
    }
}

static void test_random_large(void)
{
    static psimp_segment2 s[3000];
    static const size_t ns[3] = {30, 300, 3000};
    static const int ks[3] = {2, 3, 10};
    psimp_kinetic_options o = psimp_kinetic_options_default();
    int i, j;
    test_seed(99);
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) {
            char what[64];
            psimp_partition a, b;
            long fa, fb;
            make_family(i == 0 ? FAM_UNIFORM : (j == 1 ? FAM_AXIS : FAM_SHORT), s, ns[i], 0, 0, 10.0);
            o.crossings = ks[j];
            sprintf(what, "large n=%lu K=%d", (unsigned long)ns[i], o.crossings);
            fa = build_check(s, ns[i], &o, &a, what);
            CHECK(fa > (long)ns[i] / 10);
            if (fa >= 0 && ns[i] <= 300) {
                fb = build_check_g(s, ns[i], &o, &b, what, 1);
                CHECKM(fb == fa && same_partition(&a, &b), "%s: grid and all-pairs differ", what);
                if (fb >= 0) psimp_partition_free(&b);
            }
            if (fa >= 0) psimp_partition_free(&a);
        }
}

/* A small axis-aligned pattern with no touching and no ties gives the same face count under any
 * rotation, scale and translation. */
static void test_transform_invariance(void)
{
    static const double pat[][4] = {{0, 0, 7, 0}, {0, 0.3, 0, 5.2}, {1.1, 2.2, 6.3, 2.2}, {3.7, -1.4, 3.7, 4.1},
                                    {5.2, 3.1, 5.2, 6.9}, {-1.9, 4.4, 2.6, 4.4}, {8.1, -2.3, 8.1, 1.7}, {4.4, 5.6, 9.7, 5.6}};
    psimp_segment2 s[8];
    long ref = -1, f;
    int it;
    size_t i, n = sizeof(pat) / sizeof(pat[0]);
    test_seed(7);
    for (it = 0; it < 100; ++it) {
        double a = it ? test_range(0, 6.283185307179586) : 0.0, c = cos(a), sn = sin(a);
        double sc = it ? exp(test_range(log(0.1), log(10.0))) : 1.0;
        double tx = it % 3 == 0 ? 548875.0 : test_range(-100, 100), ty = it % 3 == 0 ? 4176972.0 : test_range(-100, 100);
        for (i = 0; i < n; ++i)
            s[i] = seg(tx + sc * (c * pat[i][0] - sn * pat[i][1]), ty + sc * (sn * pat[i][0] + c * pat[i][1]),
                       tx + sc * (c * pat[i][2] - sn * pat[i][3]), ty + sc * (sn * pat[i][2] + c * pat[i][3]));
        f = build_check(s, n, NULL, NULL, "transform");
        if (it == 0) ref = f;
        CHECKM(f == ref, "iteration %d (angle %.3f scale %.3f): %ld faces, expected %ld", it, a, sc, f, ref);
    }
    CHECK(ref > 8);
}

/* Stars whose segments pass through the centre only in decimal (not exactly in binary): the
 * snapped lines are nearly concurrent, their pairwise intersections lie within ~1e-12 and are
 * contracted to one vertex. A few configurations cannot be contracted without a 2-gon; there
 * tiny faces stay, which doubles cannot show with a positive area (the known limit, < 2%). */
/* Stars through a decimal centre (concurrent in decimal, not in binary: the snapped lines meet
 * in clusters of vertices 1e-16 to 1e-11 of R apart), symmetric decimal directions and random
 * angles, 3 to 20 segments, eight seeds, some at UTM offsets. Every one must pass the check. */
static void test_near_concurrent(void)
{
    psimp_segment2 s[20];
    int it, invalid = 0, total = 0, seed;
    size_t i, n;
    for (seed = 0; seed < 8; ++seed) {
        test_seed(77u + 1000u * (unsigned)seed);
        for (it = 0; it < 1500; ++it) {
            psimp_partition p;
            psimp_diag d;
            double ox = (seed & 4) ? 548875.0 : 0.0, oy = (seed & 4) ? 4176972.0 : 0.0;
            double cx = ox + 0.1 * (int)test_range(0, 100), cy = oy + 0.1 * (int)test_range(0, 100);
            n = 3 + (size_t)test_range(0, 18);
            for (i = 0; i < n; ++i) {
                if (it % 2) {
                    double dx = 0.1 * (int)test_range(-30, 30), dy = 0.1 * (int)test_range(-30, 30);
                    s[i] = seg(cx + dx, cy + dy, cx - dx, cy - dy);
                } else {
                    double a = test_range(0, 3.14159), r0 = test_range(0.5, 4), r1 = test_range(0.5, 4);
                    s[i] = seg(cx + r0 * cos(a), cy + r0 * sin(a), cx - r1 * cos(a), cy - r1 * sin(a));
                }
            }
            memset(&d, 0, sizeof(d));
            CHECK(psimp_kinetic_partition(s, n, NULL, &p, NULL) == PSIMP_OK);
            total++;
            if (psimp_partition_check(&p, 0.0, &d) != PSIMP_OK) {
                invalid++;
                CHECKM(0, "near-concurrent star (seed %d, case %d, n=%lu): %s", seed, it, (unsigned long)n, d.message);
            }
            psimp_partition_free(&p);
        }
    }
    test_sets += total;
    CHECKM(invalid == 0, "%d of %d near-concurrent stars fail the check", invalid, total);
}

/* Stars found by stress runs (200,000 decimal stars) that earlier versions left invalid: a 2-gon
 * elsewhere froze the whole contraction; a sub-ulp edge that no contraction may remove. */
static void test_near_concurrent_regressions(void)
{
    static const double c1[16][4] = {
        {2.965360463789013, 3.4773988009273795, 2.5421033917526197, 0.0043891898617440805},
        {5.1681110950416311, 1.4013649621673741, 1.5713269120675266, 1.2536455611388602},
        {1.6031439925485038, 4.3805078907767792, 3.72714350232655, -1.5847210959155487},
        {2.1045775037857717, 4.6790681392517079, 3.0250127525885611, -0.54447219261155611},
        {1.4094171401748665, 1.5447806820759709, 3.7793525483954742, 1.0952826887593412},
        {-1.2095237735153672, 1.695173624718554, 5.9542433848805416, 0.97106194293242998},
        {5.1246437208592299, 1.8134089122553836, 0.6570253993387789, 0.86740804495632928},
        {0.56707005572571845, 4.1685033659529491, 4.4511476732518984, -1.05505765601357},
        {2.9777052208409316, 3.5319372313191293, 2.4547933355667957, -0.67074394949718341},
        {3.1530778158511574, 1.6176590458018065, 1.8422539588585618, 0.69862253362063287},
        {2.3133800249510759, 2.5400922007475537, 3.1615503351039456, -0.1804330033449344},
        {2.0940525081963823, 4.7428726338835245, 2.9936333555157075, -0.36836608414918115},
        {2.1975324054503309, 3.1874538388511384, 3.1433223023447745, -0.36528227986303596},
        {-0.91298973850477916, 1.5344856898090447, 3.5013863335128934, 1.2479894378844598},
        {1.8964534452355619, 1.3763322911611613, 5.0023900183208667, 1.0812862189465298},
        {1.4067033902407924, 3.6984112086810903, 4.1234705856480778, -1.3398181067542068}};
    static const double c2[20][4] = {
        {9.0201349818368559, 0.71047086126745995, 11.77853525243156, -2.7986888506785421},
        {9.0641492619353752, 1.3928857137396935, 10.470637277186087, -2.7792496129971394},
        {8.821165101370319, 0.90262100342293117, 11.988256658245845, -2.8419923163151126},
        {12.63687711847043, 1.8767854530006776, 7.5365954562197057, -1.0121087948275471},
        {10.742801454970778, 0.83229738811917642, 8.9937459834701592, -0.19830065980922326},
        {11.971709297465825, 0.29375770615848695, 6.1235508969990313, -0.16468041117500962},
        {8.4840808400815817, 0.45294355788783391, 10.666118323721292, -0.30512470512460932},
        {5.704862938499188, 0.24730915995159974, 11.378219851357873, 0.027096443679287777},
        {8.5843025200907626, 0.79660314475514227, 12.148056824782989, -1.9144695733103738},
        {9.6229767294667941, 0.84567084124580894, 8.971399048110305, -3.1051780705825154},
        {9.7142542804057008, 3.4786805053618735, 9.3141658188246836, -2.8305100648538457},
        {8.4493271773106322, 0.8762871489747448, 11.125230087067116, -1.1007974351976872},
        {11.293727353162197, 0.25220481867983335, 5.975616854228555, -0.19905776745541834},
        {7.0199464548564698, 1.9222114975605102, 12.056724121150069, -1.7785449607622559},
        {12.453618287423149, 1.2363822457978051, 8.3973945682565034, -0.32421908141917755},
        {6.0772199344708682, 0.37255150893881461, 13.161671208233972, -0.19157409881306539},
        {9.9726790511142518, 1.5855591139753409, 8.7689436872712019, -2.197599958456729},
        {9.0339880986972414, 0.28755289323165967, 12.769706181567891, -1.2159381823857933},
        {8.114907503266803, 1.1537560292524016, 11.200768332328652, -1.1939171129580439},
        {9.5264871983596517, 1.5585990446594864, 9.4857897548119965, -0.68253085789440537}};
    psimp_segment2 s[20];
    size_t i;
    for (i = 0; i < 16; ++i) s[i] = seg(c1[i][0], c1[i][1], c1[i][2], c1[i][3]);
    CHECK(build_check(s, 16, NULL, NULL, "near-concurrent regression 1") > 0);
    /* a sub-ulp edge whose lines meet again 5e-14 away, beside ill-conditioned meets */
    for (i = 0; i < 20; ++i) s[i] = seg(c2[i][0], c2[i][1], c2[i][2], c2[i][3]);
    CHECK(build_check(s, 20, NULL, NULL, "near-concurrent regression 2") > 0);
}

/* Pathological for the lazy walk: everything parallel (no end walks the grid any more). The
 * answer is known: every line spans the box, n + 1 strips. Also with collinear pieces. */
static void test_all_parallel(void)
{
    psimp_segment2 s[400];
    psimp_partition p;
    size_t i, same = 0;
    long f;
    test_seed(4242);
    for (i = 0; i < 300; ++i) {
        double x = test_range(0, 100), y = test_range(0, 100), l = test_range(0.5, 20);
        s[i] = seg(x, y, x + l * cos(0.3), y + l * sin(0.3));
    }
    f = build_check(s, 300, NULL, &p, "all parallel");
    CHECKM(f == 301, "all parallel: %ld faces, want 301", f);
    if (f >= 0) { /* parallel in the world, not after snapping: one exact direction class */
        for (i = 5; i < p.line_count; ++i) same += fabs(p.lines[i].line.a) == fabs(p.lines[4].line.a) &&
                                                 fabs(p.lines[i].line.b) == fabs(p.lines[4].line.b);
        CHECKM(same + 5 == p.line_count, "%lu of %lu lines in the direction class", (unsigned long)same,
               (unsigned long)p.line_count - 5);
        psimp_partition_free(&p);
    }
    for (i = 0; i < 100; ++i) { /* 3 pieces on each of 100 horizontal lines, with gaps */
        double y = (double)i;
        s[3 * i] = seg(0, y, 1, y); s[3 * i + 1] = seg(3, y, 4, y); s[3 * i + 2] = seg(7.5, y, 8, y);
    }
    f = build_check(s, 300, NULL, NULL, "all parallel pieces");
    CHECKM(f == 101, "all parallel pieces: %ld faces, want 101", f);
    f = build_check_g(s, 300, NULL, NULL, "all parallel pieces, all pairs", 1);
    CHECK(f == 101);
}

/* Mostly parallel sets (one direction holds most lines, a few others cross it: the dominant
 * direction's rays do not walk the grid) give exactly the all-pairs answer, under random K,
 * third rule, speeds and margins, with collinear pieces and touching ends in the direction. */
static void test_mostly_parallel(void)
{
    static psimp_segment2 s[400];
    double speeds[400];
    psimp_kinetic_options o;
    int it;
    test_seed(777);
    for (it = 0; it < 300; ++it) {
        size_t n = it < 290 ? 4 + (size_t)test_range(0, 60) : 300 + (size_t)test_range(0, 90), others, i;
        double a = it % 3 == 0 ? 0.0 : test_range(0, 3.14159), c = cos(a), sn = sin(a);
        char what[64];
        psimp_partition pa, pb;
        long fa, fb;
        others = 1 + (size_t)test_range(0, it < 290 ? 4 : 8);
        for (i = 0; i < n; ++i) {
            double x = test_range(0, 20), y = test_range(0, 20), l = test_range(0.2, 8);
            if (i >= n - others) { /* perpendicular, or any direction */
                double b = test_uniform() < 0.5 ? a + 1.5707963267948966 : test_range(0, 3.14159);
                s[i] = seg(x, y, x + l * cos(b), y + l * sin(b));
            } else if (i > 0 && test_uniform() < 0.2) { /* a piece on the line of an earlier one */
                psimp_segment2 q = s[(size_t)test_range(0, (double)i) % (n - others)];
                double t0 = test_range(-1.5, 1.5), t1 = t0 + test_range(0.05, 1.0);
                if (i >= n - others) q = s[0];
                s[i] = seg(q.x0 + t0 * (q.x1 - q.x0), q.y0 + t0 * (q.y1 - q.y0), q.x0 + t1 * (q.x1 - q.x0), q.y0 + t1 * (q.y1 - q.y0));
            } else {
                s[i] = seg(x, y, x + l * c, y + l * sn);
            }
            if (it % 3 == 0) { s[i].x0 = floor(s[i].x0); s[i].y0 = floor(s[i].y0); s[i].x1 = floor(s[i].x1); s[i].y1 = floor(s[i].y1); }
        }
        random_options(&o, speeds, n);
        sprintf(what, "mostly parallel it=%d n=%lu K=%d", it, (unsigned long)n, o.crossings);
        fa = build_check(s, n, &o, &pa, what);
        if (fa < 0) continue;
        fb = build_check_g(s, n, &o, &pb, what, 1);
        CHECKM(fb == fa && same_partition(&pa, &pb), "%s: grid and all-pairs differ (%ld vs %ld faces)", what, fa, fb);
        if (fb >= 0) psimp_partition_free(&pb);
        psimp_partition_free(&pa);
    }
}

/* The same little scene at extreme magnitudes and offsets: the frame handles all of them. */
static void test_extreme_coordinates(void)
{
    static const double sc[6][3] = {{1e300, 0, 0}, {1e150, 0, 0}, {1e-300, 0, 0}, {1e-200, 0, 0}, {1, 1e15, 1e15},
                                    {3, 548875.1, 4176972.3}};
    psimp_segment2 s[3];
    int i;
    for (i = 0; i < 6; ++i) {
        double k = sc[i][0], ox = sc[i][1], oy = sc[i][2];
        s[0] = seg(ox - k, oy - k, ox + k, oy + k);
        s[1] = seg(ox - k, oy + k, ox + k, oy - k);
        s[2] = seg(ox, oy + 0.5 * k, ox + k, oy + 0.5 * k);
        CHECKM(build_check(s, 3, NULL, NULL, "extreme") == 6, "scale %g offset %g", k, ox);
    }
}

static void test_box_boundary(void)
{
    psimp_segment2 s[4];
    psimp_kinetic_options o = psimp_kinetic_options_default();
    psimp_partition p;
    o.box_margin = 1e-14;
    s[0] = seg(0, 0, 10, 0);    /* bottom of the box */
    s[1] = seg(0, 0, 0, 10);    /* left side */
    s[2] = seg(3, 0, 3, 10);    /* spans the box */
    s[3] = seg(0, 10, 10, 10);  /* top */
    CHECK(build_check(s, 4, &o, &p, "box boundary") == 2);
    CHECK(p.line_count == 5); /* three of them merged into box sides */
    psimp_partition_free(&p);
}

static void test_determinism(void)
{
    static psimp_segment2 s[500];
    psimp_partition a, b;
    psimp_kinetic_options o = psimp_kinetic_options_default();
    test_seed(4242);
    make_family(FAM_UNIFORM, s, 250, 548875.0, 4176972.0, 30.0);
    make_family(FAM_GRID, s + 250, 250, 548875.0, 4176972.0, 40.0);
    o.crossings = 1;
    CHECK(build_check(s, 500, &o, &a, "determinism 1") > 0);
    CHECK(build_check(s, 500, &o, &b, "determinism 2") > 0);
    CHECK(same_partition(&a, &b));
    psimp_partition_free(&a);
    psimp_partition_free(&b);
}

static void test_fault_injection(void)
{
    int i;
    psimp_segment2 s[12];
    psimp_partition p;
    psimp_result r;
    test_seed(5);
    make_family(FAM_GRID, s, 12, 0, 0, 1.0);
    FAULT_INJECT(r, { r = psimp_kinetic_partition(s, 12, NULL, &p, NULL); psimp_partition_free(&p); });
    make_family(FAM_COLLINEAR, s, 12, 0, 0, 1.0);
    FAULT_INJECT(r, { r = psimp_kinetic_partition(s, 12, NULL, &p, NULL); psimp_partition_free(&p); });
    /* a decimal star through (0.1, 0.1): 24 exact vertices contracted to 15, so the cluster
     * contraction runs (and its allocations fail) too */
    for (i = 0; i < 5; ++i) {
        static const double d[5][2] = {{-2.3, -1.9}, {-1.0, -0.2}, {0.3, 1.5}, {1.6, -2.9}, {2.9, -1.2}};
        s[i] = seg(0.1 + d[i][0], 0.1 + d[i][1], 0.1 - d[i][0], 0.1 - d[i][1]);
    }
    CHECK(build_check(s, 5, NULL, &p, "decimal star") > 0);
    CHECK(p.vertex_count == 15);
    psimp_partition_free(&p);
    FAULT_INJECT(r, { r = psimp_kinetic_partition(s, 5, NULL, &p, NULL); psimp_partition_free(&p); });
    for (i = 0; i < 12; ++i) { /* mostly parallel: the dominant direction's set-up fails too */
        double x = test_range(0, 10), y = test_range(0, 10);
        s[i] = i < 9 ? seg(x, y, x + 2.0, y + 1.0) : seg(x, y, x - 1.0, y + 2.0);
    }
    FAULT_INJECT(r, { r = psimp_kinetic_partition(s, 12, NULL, &p, NULL); psimp_partition_free(&p); });
}

int main(void)
{
    RUN(test_two_crossing);
    RUN(test_empty_and_one);
    RUN(test_short_stopped_by_long);
    RUN(test_crossings_k1);
    RUN(test_third_rule);
    RUN(test_collinear_pieces);
    RUN(test_star);
    RUN(test_nan_and_arguments);
    RUN(test_cancel);
    RUN(test_near_concurrent);
    RUN(test_near_concurrent_regressions);
    RUN(test_all_parallel);
    RUN(test_mostly_parallel);
    RUN(test_extreme_coordinates);
    RUN(test_box_boundary);
    RUN(test_transform_invariance);
    RUN(test_determinism);
    RUN(test_fault_injection);
    RUN(test_random_small);
    RUN(test_random_large);
    printf("%ld partitions built and checked\n", test_sets);
    return TEST_END();
}
