/* tests/test_partition.c - the homogeneous geometry and the partition validator on hand-made
 * partitions with known answers, and on deliberately broken ones. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"

/* Box [0,2]x[0,1] (world) cut by x = 1 into two squares; frame centre (1, 0.5), scale 2. */
static psimp_result make_two_squares(psimp_partition *p)
{
    static const double vx[6] = {0, 1, 2, 2, 1, 0}, vy[6] = {0, 0, 0, 1, 1, 1};
    /* lines: 0 bottom, 1 right, 2 top, 3 left (box), 4 the cut x = 1 (upwards) */
    static const double la[5] = {0, 1, 0, -1, 1}, lb[5] = {-1, 0, 1, 0, 0}, lc[5] = {0, -2, -1, 0, -1};
    /* face 0: 0 -> 1 -> 4 -> 5 ; face 1: 1 -> 2 -> 3 -> 4 */
    static const psimp_index org[8] = {0, 1, 4, 5, 1, 2, 3, 4}, lin[8] = {0, 4, 2, 3, 0, 1, 2, 4};
    static const psimp_index twn[8] = {PSIMP_NONE, 7, PSIMP_NONE, PSIMP_NONE, PSIMP_NONE, PSIMP_NONE, PSIMP_NONE, 1};
    static const psimp_index v0[6] = {0, 0, 0, 1, 2, 2}, v1[6] = {3, 4, 1, 2, 4, 3};
    int i;
    memset(p, 0, sizeof(*p));
    p->frame.cx = 1.0; p->frame.cy = 0.5; p->frame.scale = 2.0;
    p->box[0] = 0; p->box[1] = 0; p->box[2] = 2; p->box[3] = 1;
    p->line_count = 5; p->vertex_count = 6; p->halfedge_count = 8; p->face_count = 2;
    p->lines = (psimp_partition_line *)calloc(5, sizeof(psimp_partition_line));
    p->vertices = (psimp_partition_vertex *)calloc(6, sizeof(psimp_partition_vertex));
    p->halfedges = (psimp_partition_halfedge *)calloc(8, sizeof(psimp_partition_halfedge));
    p->faces = (psimp_partition_face *)calloc(2, sizeof(psimp_partition_face));
    test_live_blocks += 4; /* freed by psimp_partition_free through the counting hooks */
    for (i = 0; i < 5; ++i) {
        psimp_line2 w;
        w.a = la[i]; w.b = lb[i]; w.c = lc[i];
        p->lines[i].line = psimp_frame_line_from_world(&p->frame, w);
        p->lines[i].is_boundary = i < 4;
    }
    for (i = 0; i < 6; ++i) {
        psimp_vec2 q;
        q.x = vx[i]; q.y = vy[i];
        q = psimp_frame_from_world(&p->frame, q);
        p->vertices[i].x = q.x; p->vertices[i].y = q.y;
        p->vertices[i].line0 = v0[i]; p->vertices[i].line1 = v1[i];
    }
    for (i = 0; i < 8; ++i) {
        p->halfedges[i].origin = org[i]; p->halfedges[i].line = lin[i];
        p->halfedges[i].twin = twn[i]; p->halfedges[i].face = (psimp_index)(i / 4);
    }
    p->faces[0].first = 0; p->faces[0].count = 4;
    p->faces[1].first = 4; p->faces[1].count = 4;
    return PSIMP_OK;
}

static void test_geometry(void)
{
    psimp_vec2 p, q, r;
    psimp_line2 l1, l2, l3;
    psimp_point2 m;
    psimp_vec2 e;
    p.x = 0; p.y = 0; q.x = 2; q.y = 0; r.x = 1; r.y = -1;
    l1 = psimp_line2_join(p, q);
    CHECK(fabs(l1.a * l1.a + l1.b * l1.b - 1.0) < 1e-15);
    CHECK(psimp_line2_distance(l1, r) < 0.0); /* right of the direction p->q: negative */
    p.x = 1; p.y = -5; q.x = 1; q.y = 5;
    l2 = psimp_line2_join(p, q);
    m = psimp_line2_meet(l1, l2);
    CHECK(psimp_point2_euclid(m, &e));
    CHECK(fabs(e.x - 1.0) < 1e-15 && fabs(e.y) < 1e-15);
    CHECK(fabs(fabs(m.w) - 1.0) < 1e-15); /* w = sin of the angle */
    CHECK(fabs(psimp_line2_angle(l1, l2) - 1.5707963267948966) < 1e-15);
    CHECK(fabs(psimp_line2_dot2d(l1, l2)) < 1e-15);
    /* three concurrent lines: det 0; a parallel shifted one: det = distance for orthogonal i */
    p.x = -1; p.y = -1; q.x = 3; q.y = 3;
    l3 = psimp_line2_join(p, q);
    CHECK(fabs(psimp_line2_det(l1, l2, l3)) > 1e-3);
    p.x = 1; p.y = 7; /* a third line through the meet point (1, 0): concurrent */
    CHECK(fabs(psimp_line2_det(l1, l2, psimp_line2_join(e, p))) < 1e-15);
    p.x = 1.25; p.y = -5; q.x = 1.25; q.y = 5;
    l3 = psimp_line2_join(p, q);
    CHECK(fabs(fabs(psimp_line2_det(l2, l1, l3)) - 0.25) < 1e-15); /* eq. 5 with sin = 1 */
    /* frames: world line -> normalized -> world is the identity */
    {
        psimp_frame f;
        psimp_line2 w, back;
        psimp_vec2 a, b;
        f.cx = 548875.0; f.cy = 4176972.0; f.scale = 250.0;
        a.x = 548900.0; a.y = 4177000.0; b.x = 548700.0; b.y = 4176900.0;
        w = psimp_line2_join(a, b);
        back = psimp_frame_line_to_world(&f, psimp_frame_line_from_world(&f, w));
        CHECK(fabs(back.c - w.c) < 1e-6);
        a = psimp_frame_to_world(&f, psimp_frame_from_world(&f, a));
        CHECK(fabs(a.x - 548900.0) < 1e-9);
        CHECK(fabs(psimp_line2_distance(psimp_frame_line_from_world(&f, w), psimp_frame_from_world(&f, b))) < 1e-12);
    }
    {
        psimp_line2 z = {0, 0, 1};
        z = psimp_line2_normalize(z);
        CHECK(z.a == 0 && z.b == 0 && z.c == 0);
    }
}

static void test_valid_two_squares(void)
{
    psimp_partition p;
    psimp_diag d;
    make_two_squares(&p);
    CHECKM(psimp_partition_check(&p, 0, &d) == PSIMP_OK, "%s", d.message);
    CHECK(psimp_partition_edge_count(&p) == 7);
    CHECK(fabs(psimp_partition_face_area(&p, 0) - 1.0) < 1e-12);
    CHECK(psimp_partition_count_orthogonal(&p, 1e-4) == 0); /* only box pairs */
    {
        psimp_partition c;
        CHECK(psimp_partition_copy(&p, &c) == PSIMP_OK);
        CHECK(psimp_partition_check(&c, 0, NULL) == PSIMP_OK);
        CHECK(memcmp(c.halfedges, p.halfedges, 8 * sizeof(*c.halfedges)) == 0);
        psimp_partition_free(&c);
        psimp_partition_free(&c); /* twice is fine */
    }
    psimp_partition_free(&p);
}

static void test_broken_partitions(void)
{
    psimp_partition p;
    psimp_diag d;
    /* a vertex moved off its line */
    make_two_squares(&p);
    p.vertices[1].x += 1e-3;
    CHECK(psimp_partition_check(&p, 0, &d) == PSIMP_ERR_INTERNAL);
    psimp_partition_free(&p);
    /* a wrong twin */
    make_two_squares(&p);
    p.halfedges[1].twin = 5;
    CHECK(psimp_partition_check(&p, 0, &d) == PSIMP_ERR_INTERNAL);
    psimp_partition_free(&p);
    /* clockwise face */
    make_two_squares(&p);
    {
        psimp_index t = p.halfedges[1].origin;
        p.halfedges[1].origin = p.halfedges[3].origin;
        p.halfedges[3].origin = t;
    }
    CHECK(psimp_partition_check(&p, 0, &d) == PSIMP_ERR_INTERNAL);
    psimp_partition_free(&p);
    /* out of range index */
    make_two_squares(&p);
    p.halfedges[2].origin = 99;
    CHECK(psimp_partition_check(&p, 0, &d) == PSIMP_ERR_INTERNAL);
    CHECK(strlen(d.message) > 0);
    psimp_partition_free(&p);
    /* a cut line that is not where the vertices are (vertices stay, line moves) */
    make_two_squares(&p);
    p.lines[4].line.c += 0.01;
    CHECK(psimp_partition_check(&p, 0, &d) == PSIMP_ERR_INTERNAL);
    psimp_partition_free(&p);
    /* a zeroed partition is not valid, and freeing it is fine */
    memset(&p, 0, sizeof(p));
    CHECK(psimp_partition_check(&p, 0, &d) != PSIMP_OK);
    psimp_partition_free(&p);
    CHECK(psimp_partition_check(NULL, 0, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
}

static void test_result_strings(void)
{
    CHECK(strcmp(psimp_result_string(PSIMP_OK), "success") == 0);
    CHECK(strlen(psimp_result_string(PSIMP_ERR_OUT_OF_MEMORY)) > 0);
    CHECK(strcmp(psimp_result_string((psimp_result)-999), "unknown result code") == 0);
    CHECK(strcmp(psimp_version_string(), "0.1.0") == 0);
    CHECK(PSIMP_VERSION == 100);
}

static void test_copy_fault_injection(void)
{
    psimp_partition p, c;
    psimp_result r;
    make_two_squares(&p);
    FAULT_INJECT(r, { r = psimp_partition_copy(&p, &c); psimp_partition_free(&c); });
    FAULT_INJECT(r, { r = psimp_partition_check(&p, 0, NULL); });
    {   /* the orthogonal count reports a failed allocation instead of a count of 0 */
        size_t n = 1, want = 0;
        CHECK(psimp_partition_orthogonal_pairs(&p, 1e-4, &want) == PSIMP_OK);
        CHECK(want == psimp_partition_count_orthogonal(&p, 1e-4));
        FAULT_INJECT(r, { r = psimp_partition_orthogonal_pairs(&p, 1e-4, &n); if (r == PSIMP_OK) CHECK(n == want); else CHECK(n == 0); });
        CHECK(psimp_partition_orthogonal_pairs(NULL, 1e-4, &n) == PSIMP_ERR_INVALID_ARGUMENT && n == 0);
        CHECK(psimp_partition_orthogonal_pairs(&p, 1e-4, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    }
    psimp_partition_free(&p);
}

static void test_edges_and_mesh(void)
{
    psimp_partition p;
    psimp_segment2 *e = NULL;
    psimp_mesh m;
    size_t n = 0, i;
    double len = 0.0;
    make_two_squares(&p);
    CHECK(psimp_partition_edges_world(&p, &e, &n) == PSIMP_OK);
    CHECK(n == 7);
    for (i = 0; i < n; ++i) len += hypot(e[i].x1 - e[i].x0, e[i].y1 - e[i].y0);
    CHECK(fabs(len - 7.0) < 1e-12); /* 2 + 2 + 1 + 1 + the cut 1 */
    psimp_partition_free_array(&p, e, n * sizeof(*e));
    CHECK(psimp_partition_to_mesh(&p, 3.0, &m) == PSIMP_OK);
    CHECK(m.face_count == 2 && m.vertex_count == 6 && m.face_offsets[2] == 8);
    CHECK(m.positions[2] == 3.0 && fabs(m.positions[3 * 2] - 2.0) < 1e-12);
    psimp_mesh_free(&m);
    psimp_mesh_free(&m);
    psimp_partition_free(&p);
}

/* The radix sort of u64-keyed records (psimp__sort_u64, used by the validator and the
 * simplification's rebuild) orders exactly as the stable merge sort: records of 8 and 16 bytes,
 * keys with many ties, keys that differ only in high or only in low bits, sizes around its
 * switch to the merge sort. The payload of a 16-byte record is its input index, so stability is
 * checked too. */
static void test_sort_u64_matches_merge_sort(void)
{
    static const size_t sizes[] = {0, 1, 2, 63, 64, 65, 1000, 4099};
    uint64_t state = 12345;
    size_t si, i;
    int mode, width;
    for (si = 0; si < sizeof(sizes) / sizeof(sizes[0]); ++si)
        for (mode = 0; mode < 4; ++mode)
            for (width = 1; width <= 2; ++width) {
                size_t n = sizes[si];
                uint64_t *a = (uint64_t *)malloc((n ? n : 1) * 2 * sizeof(uint64_t));
                uint64_t *b = (uint64_t *)malloc((n ? n : 1) * 2 * sizeof(uint64_t));
                for (i = 0; i < n; ++i) {
                    uint64_t k;
                    state = state * 6364136223846793005ull + 1442695040888963407ull;
                    k = state;
                    if (mode == 1) k = (k >> 60) << 32 | (k >> 61); /* few distinct keys: ties */
                    if (mode == 2) k &= 0xFFFF000000000000ull;      /* high bits only */
                    if (mode == 3) k &= 0x7FFull;                   /* one digit only */
                    a[width * i] = k;
                    if (width == 2) a[width * i + 1] = (uint64_t)i;
                }
                if (n) memcpy(b, a, n * width * sizeof(uint64_t));
                CHECK(psimp__sort_u64(NULL, a, n, width * sizeof(uint64_t)) == PSIMP_OK);
                CHECK(psimp__sort(NULL, b, n, width * sizeof(uint64_t), psimp__cmp_u64_key, NULL) == PSIMP_OK);
                CHECKM(n == 0 || memcmp(a, b, n * width * sizeof(uint64_t)) == 0, "size %lu mode %d width %d",
                       (unsigned long)n, mode, width);
                for (i = 1; i < n; ++i) CHECK(a[width * (i - 1)] <= a[width * i]);
                free(a);
                free(b);
            }
}

/* A flat corner next to a short edge, at a T-junction whose two lines are 0.2 degrees apart: the
 * junction is off its lines by rounding of about 1e-16 / sin(0.2 deg) (an intersection of near
 * parallel lines is badly conditioned), which the convexity check allows over the short edge;
 * a bend a few times larger still fails. Left face: (-1,-1) (0,-1) t (0,1e-4) (-1,1e-4), the
 * corner at t = (0, 0) flat, the edge after it 1e-4 long. */
static void test_flat_corner_rounding(void)
{
    psimp_segment2 s[3];
    psimp_partition p;
    psimp_vec2 wt, wd;
    psimp_index t = PSIMP_NONE, d = PSIMP_NONE;
    size_t i;
    double len, x0, ang = 0.2 * 3.14159265358979323846 / 180.0;
    psimp_diag dg;
    s[0].x0 = 0; s[0].y0 = -1; s[0].x1 = 0; s[0].y1 = 1;       /* V: x = 0 */
    s[1].x0 = -1; s[1].y0 = 1e-4; s[1].x1 = 1; s[1].y1 = 1e-4; /* G: y = 1e-4 */
    s[2].x0 = 0; s[2].y0 = 0; s[2].x1 = sin(ang); s[2].y1 = -cos(ang); /* H: from V, 0.2 deg off it */
    CHECK(psimp_kinetic_partition(s, 3, NULL, &p, NULL) == PSIMP_OK);
    CHECK(psimp_partition_check(&p, 1e-6, NULL) == PSIMP_OK);
    wt.x = 0; wt.y = 0; wd.x = 0; wd.y = 1e-4;
    wt = psimp_frame_from_world(&p.frame, wt);
    wd = psimp_frame_from_world(&p.frame, wd);
    for (i = 0; i < p.vertex_count; ++i) {
        double et = fabs(p.vertices[i].x - wt.x) + fabs(p.vertices[i].y - wt.y);
        double ed = fabs(p.vertices[i].x - wd.x) + fabs(p.vertices[i].y - wd.y);
        if (et < 1e-12) t = (psimp_index)i;
        if (ed < 1e-12) d = (psimp_index)i;
    }
    CHECK(t != PSIMP_NONE && d != PSIMP_NONE);
    if (t == PSIMP_NONE || d == PSIMP_NONE) { psimp_partition_free(&p); return; }
    len = p.vertices[d].y - p.vertices[t].y;
    x0 = p.vertices[t].x;
    /* t into the left face: its corner there turns reflex by delta / len */
    p.vertices[t].x = x0 - 1.5e-9 * len;
    CHECKM(psimp_partition_check(&p, 1e-6, &dg) == PSIMP_OK, "a bend of 1.5e-9 rad at t: %s", dg.message);
    p.vertices[t].x = x0 - 6e-9 * len;
    CHECK(psimp_partition_check(&p, 1e-6, &dg) != PSIMP_OK && strstr(dg.message, "not convex") != NULL);
    p.vertices[t].x = x0;
    psimp_partition_free(&p);
}

int main(void)
{
    RUN(test_edges_and_mesh);
    RUN(test_sort_u64_matches_merge_sort);
    RUN(test_geometry);
    RUN(test_valid_two_squares);
    RUN(test_broken_partitions);
    RUN(test_flat_corner_rounding);
    RUN(test_result_strings);
    RUN(test_copy_fault_injection);
    return TEST_END();
}
