/* tests/test_svg.c - the SVG pictures (>>svg): well-formedness, histogram counts on hand-made
 * partitions, colouring, escaping, determinism, mesh culling, write failures, fault injection.
 * Partitions are built by hand here (static arrays or plain malloc), not through >>partition. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"

/* ---- a memory sink for the write callback (plain malloc: not counted by the test allocator) ---- */
typedef struct membuf {
    char *data;
    size_t size, cap;
    long calls, fail_at; /* the call with index fail_at fails; -1: never */
} membuf;

static int mem_write(void *user, const void *data, size_t size)
{
    membuf *m = (membuf *)user;
    if (m->fail_at >= 0 && m->calls == m->fail_at) { m->calls++; return 1; }
    m->calls++;
    if (m->size + size + 1 > m->cap) {
        size_t cap = m->cap ? m->cap : 4096;
        char *d;
        while (cap < m->size + size + 1) cap *= 2;
        d = (char *)realloc(m->data, cap);
        if (!d) return 1;
        m->data = d;
        m->cap = cap;
    }
    memcpy(m->data + m->size, data, size);
    m->size += size;
    m->data[m->size] = '\0';
    return 0;
}
static membuf mem_make(void) { membuf m; memset(&m, 0, sizeof(m)); m.fail_at = -1; return m; }
static void mem_free(membuf *m) { free(m->data); memset(m, 0, sizeof(*m)); m->fail_at = -1; }

static size_t count_str(const char *s, const char *needle)
{
    size_t n = 0, k = strlen(needle);
    if (!s) return 0;
    while ((s = strstr(s, needle)) != NULL) { n++; s += k; }
    return n;
}

/* starts with <svg, ends with </svg>, <g> balanced, no nan/inf, every < closed by a > */
static int well_formed(const membuf *m)
{
    size_t opens = 0, i;
    int in_tag = 0;
    if (!m->data || strncmp(m->data, "<svg", 4) != 0) return 0;
    if (m->size < 7 || strcmp(m->data + m->size - 7, "</svg>\n") != 0) return 0;
    if (count_str(m->data, "<g>") + count_str(m->data, "<g ") != count_str(m->data, "</g>")) return 0;
    if (strstr(m->data, "nan") || strstr(m->data, "inf") || strstr(m->data, "NAN") || strstr(m->data, "INF")) return 0;
    for (i = 0; i < m->size; ++i) {
        if (m->data[i] == '<') { if (in_tag) return 0; in_tag = 1; opens++; }
        else if (m->data[i] == '>') { if (!in_tag) return 0; in_tag = 0; }
    }
    return !in_tag && opens > 0;
}

/* ---- the hand-made partition ----
 * World box [0,4] x [0,2]; frame centre (2, 1), scale 2, so normalized [-1,1] x [-0.5,0.5].
 * A vertical line at x = 2 splits it into two squares; the right square is split by its
 * diagonal (2,0)-(4,2) into two triangles.
 *   V5 ---- V4 ---- V3        F0: V0 V1 V4 V5   F1: V1 V3 V4   F2: V1 V2 V3
 *   |  F0   |  F1 / |
 *   |       |  / F2 |         lines: 0 bottom, 1 right, 2 top, 3 left, 4 middle, 5 diagonal
 *   V0 ---- V1 ---- V2
 * Pairs at vertices, box sides counted (is_boundary cleared): corners and V4 one orthogonal pair
 * each (5); V1 and V3 three lines each: one orthogonal pair and two at 45 degrees. So 10 pairs,
 * 6 orthogonal, 4 deviating 45. With the box sides marked only middle x diagonal at V1 remains.
 * Edges: 6 on the box + middle + diagonal = 8; world lengths seven times 2, once 2 sqrt 2. */
#define R2 0.70710678118654752440
static psimp_partition_line hp_lines[6];
static psimp_partition_vertex hp_vertices[6] = {
    {-1.0, -0.5, 3, 0}, {0.0, -0.5, 4, 0}, {1.0, -0.5, 1, 0}, {1.0, 0.5, 1, 2}, {0.0, 0.5, 4, 2}, {-1.0, 0.5, 3, 2}};
static psimp_partition_halfedge hp_halfedges[10] = {
    {0, 0, PSIMP_NONE, 0}, {1, 4, 6, 0}, {4, 2, PSIMP_NONE, 0}, {5, 3, PSIMP_NONE, 0},
    {1, 5, 9, 1}, {3, 2, PSIMP_NONE, 1}, {4, 4, 1, 1},
    {1, 0, PSIMP_NONE, 2}, {2, 1, PSIMP_NONE, 2}, {3, 5, 4, 2}};
static psimp_partition_face hp_faces[3] = {{0, 4}, {4, 3}, {7, 3}};
static psimp_segment2 hp_segments[2] = {{2.0, 0.5, 2.0, 1.5}, {2.5, 0.5, 3.5, 1.5}};

static psimp_partition hand_partition_marked(int mark_boundary)
{
    static const double abc[6][3] = {{0, 1, 0.5}, {1, 0, -1}, {0, 1, -0.5}, {1, 0, 1}, {1, 0, 0},
                                     {R2, -R2, -0.5 * R2}};
    psimp_partition p;
    int i;
    memset(&p, 0, sizeof(p));
    memset(hp_lines, 0, sizeof(hp_lines));
    for (i = 0; i < 6; ++i) {
        hp_lines[i].line.a = abc[i][0]; hp_lines[i].line.b = abc[i][1]; hp_lines[i].line.c = abc[i][2];
        hp_lines[i].is_boundary = mark_boundary && i < 4;
    }
    p.frame.cx = 2.0; p.frame.cy = 1.0; p.frame.scale = 2.0;
    p.box[0] = 0.0; p.box[1] = 0.0; p.box[2] = 4.0; p.box[3] = 2.0;
    p.line_count = 6; p.vertex_count = 6; p.halfedge_count = 10; p.face_count = 3;
    p.lines = hp_lines; p.vertices = hp_vertices; p.halfedges = hp_halfedges; p.faces = hp_faces;
    p.segment_count = 2; p.segments = hp_segments;
    return p;
}
static psimp_partition hand_partition(void) { return hand_partition_marked(1); }

/* ---- a grid partition (plain malloc): C x R cells of varying sizes, every third cell split by
 * a diagonal; twins found by brute force. ---- */
typedef struct grid { psimp_partition p; } grid;

static void grid_free(grid *g)
{
    free(g->p.lines); free(g->p.vertices); free(g->p.halfedges); free(g->p.faces); free(g->p.segments);
    memset(g, 0, sizeof(*g));
}

static void grid_make(grid *g, int C, int R, double x0, double y0, int diagonals)
{
    psimp_partition *p = &g->p;
    double xs[64], ys[64], cx, cy, sc;
    int i, j, nl, nh = 0, nf = 0;
    size_t a, b;
    memset(g, 0, sizeof(*g));
    xs[0] = x0; ys[0] = y0;
    for (i = 1; i <= C; ++i) xs[i] = xs[i - 1] + 3.0 + (double)((i * 7) % 5);
    for (j = 1; j <= R; ++j) ys[j] = ys[j - 1] + 2.0 + (double)((j * 3) % 4);
    cx = 0.5 * (xs[0] + xs[C]); cy = 0.5 * (ys[0] + ys[R]);
    sc = sqrt((xs[C] - cx) * (xs[C] - cx) + (ys[R] - cy) * (ys[R] - cy));
    p->frame.cx = cx; p->frame.cy = cy; p->frame.scale = sc;
    p->box[0] = xs[0]; p->box[1] = ys[0]; p->box[2] = xs[C]; p->box[3] = ys[R];
    p->lines = (psimp_partition_line *)calloc((size_t)(C + 1 + R + 1 + C * R), sizeof(psimp_partition_line));
    p->vertices = (psimp_partition_vertex *)calloc((size_t)((C + 1) * (R + 1)), sizeof(psimp_partition_vertex));
    p->halfedges = (psimp_partition_halfedge *)calloc((size_t)(6 * C * R), sizeof(psimp_partition_halfedge));
    p->faces = (psimp_partition_face *)calloc((size_t)(2 * C * R), sizeof(psimp_partition_face));
    for (i = 0; i <= C; ++i) {
        p->lines[i].line.a = 1; p->lines[i].line.c = -(xs[i] - cx) / sc;
        p->lines[i].is_boundary = i == 0 || i == C;
    }
    for (j = 0; j <= R; ++j) {
        p->lines[C + 1 + j].line.b = 1; p->lines[C + 1 + j].line.c = -(ys[j] - cy) / sc;
        p->lines[C + 1 + j].is_boundary = j == 0 || j == R;
    }
    nl = C + R + 2;
    for (j = 0; j <= R; ++j)
        for (i = 0; i <= C; ++i) {
            psimp_partition_vertex *v = &p->vertices[j * (C + 1) + i];
            v->x = (xs[i] - cx) / sc; v->y = (ys[j] - cy) / sc;
            v->line0 = (psimp_index)i; v->line1 = (psimp_index)(C + 1 + j);
        }
    for (j = 0; j < R; ++j)
        for (i = 0; i < C; ++i) {
            psimp_index v00 = (psimp_index)(j * (C + 1) + i), v10 = v00 + 1;
            psimp_index v01 = v00 + (psimp_index)(C + 1), v11 = v01 + 1;
            psimp_index lb = (psimp_index)(C + 1 + j), lt = lb + 1, ll = (psimp_index)i, lr = ll + 1;
            psimp_index loop[2][4][2];
            int nloop, k, f, cnt[2];
            if (diagonals && (i + j * C) % 3 == 1) {
                psimp_index ld = (psimp_index)nl;
                psimp_vec2 q0, q1;
                q0.x = p->vertices[v00].x; q0.y = p->vertices[v00].y;
                q1.x = p->vertices[v11].x; q1.y = p->vertices[v11].y;
                p->lines[nl++].line = psimp_line2_join(q0, q1);
                nloop = 2; cnt[0] = cnt[1] = 3;
                loop[0][0][0] = v00; loop[0][0][1] = lb; loop[0][1][0] = v10; loop[0][1][1] = lr;
                loop[0][2][0] = v11; loop[0][2][1] = ld;
                loop[1][0][0] = v00; loop[1][0][1] = ld; loop[1][1][0] = v11; loop[1][1][1] = lt;
                loop[1][2][0] = v01; loop[1][2][1] = ll;
            } else {
                nloop = 1; cnt[0] = 4;
                loop[0][0][0] = v00; loop[0][0][1] = lb; loop[0][1][0] = v10; loop[0][1][1] = lr;
                loop[0][2][0] = v11; loop[0][2][1] = lt; loop[0][3][0] = v01; loop[0][3][1] = ll;
            }
            for (f = 0; f < nloop; ++f) {
                p->faces[nf].first = (psimp_index)nh; p->faces[nf].count = (psimp_index)cnt[f];
                for (k = 0; k < cnt[f]; ++k) {
                    p->halfedges[nh].origin = loop[f][k][0]; p->halfedges[nh].line = loop[f][k][1];
                    p->halfedges[nh].twin = PSIMP_NONE; p->halfedges[nh].face = (psimp_index)nf;
                    nh++;
                }
                nf++;
            }
        }
    p->line_count = (size_t)nl; p->vertex_count = (size_t)((C + 1) * (R + 1));
    p->halfedge_count = (size_t)nh; p->face_count = (size_t)nf;
    for (a = 0; a < p->face_count; ++a) { /* twins: the reversed edge in another face */
        psimp_partition_face fa = p->faces[a];
        psimp_index k;
        for (k = 0; k < fa.count; ++k) {
            psimp_index h = fa.first + k, o0 = p->halfedges[h].origin;
            psimp_index o1 = p->halfedges[fa.first + (k + 1) % fa.count].origin;
            for (b = 0; b < p->face_count; ++b) {
                psimp_partition_face fb = p->faces[b];
                psimp_index m;
                if (b == a) continue;
                for (m = 0; m < fb.count; ++m)
                    if (p->halfedges[fb.first + m].origin == o1 &&
                        p->halfedges[fb.first + (m + 1) % fb.count].origin == o0)
                        p->halfedges[h].twin = fb.first + m;
            }
        }
    }
}

/* ---- tests ---- */

static void test_number_format(void)
{
    char b[32];
    psimp__svg_fmt(b, 0.0, 2); CHECK(strcmp(b, "0") == 0);
    psimp__svg_fmt(b, -0.001, 2); CHECKM(strcmp(b, "0") == 0, "%s", b);
    psimp__svg_fmt(b, 12.5, 2); CHECK(strcmp(b, "12.5") == 0);
    psimp__svg_fmt(b, 12.0, 2); CHECK(strcmp(b, "12") == 0);
    psimp__svg_fmt(b, -3.14159, 2); CHECKM(strcmp(b, "-3.14") == 0, "%s", b);
    psimp__svg_fmt(b, 0.125, 3); CHECK(strcmp(b, "0.125") == 0);
    psimp__svg_fmt(b, 0.07, 2); CHECKM(strcmp(b, "0.07") == 0, "%s", b);
    psimp__svg_fmt(b, 99.999, 2); CHECKM(strcmp(b, "100") == 0, "%s", b);
    psimp__svg_fmt(b, 548875.256, 1); CHECKM(strcmp(b, "548875.3") == 0, "%s", b);
    psimp__svg_fmt(b, sqrt(-1.0), 2); CHECK(strcmp(b, "0") == 0);
    psimp__svg_fmt(b, 1e300, 2); CHECKM(strcmp(b, "100000000000000") == 0, "%s", b);
}

static void test_histograms_hand(void)
{
    psimp_partition p = hand_partition();
    psimp_partition_stats st;
    size_t ab[5], lb[4], lb2[2], sum = 0;
    int i;
    psimp_diag diag;
    CHECKM(psimp_partition_check(&p, 0.0, &diag) == PSIMP_OK, "%s", diag.message);
    CHECK(psimp_partition_histograms(&p, ab, 5, 0.0, lb, 4, 0.0, NULL, &st) == PSIMP_OK);
    CHECK(st.pair_count == 1 && st.orthogonal_count == 0);
    CHECK(ab[0] == 0 && ab[2] == 1);
    CHECK(st.orthogonal_count == psimp_partition_count_orthogonal(&p, PSIMP_ORTHOGONAL_DEGREES));
    CHECK(st.edge_count == psimp_partition_edge_count(&p));
    p = hand_partition_marked(0);
    CHECK(psimp_partition_histograms(&p, ab, 5, 0.0, lb, 4, 0.0, NULL, &st) == PSIMP_OK);
    CHECK(st.orthogonal_count == psimp_partition_count_orthogonal(&p, PSIMP_ORTHOGONAL_DEGREES));
    CHECK(st.line_count == 6 && st.vertex_count == 6 && st.face_count == 3);
    CHECKM(st.edge_count == 8, "%zu", st.edge_count);
    CHECKM(st.pair_count == 10, "%zu", st.pair_count);
    CHECKM(st.orthogonal_count == 6, "%zu", st.orthogonal_count);
    CHECK(st.angle_range_degrees == 90.0);
    CHECK(fabs(st.length_min - 2.0) < 1e-12 && fabs(st.length_max - 2.0 * sqrt(2.0)) < 1e-12);
    CHECK(fabs(st.length_range - st.length_max) < 1e-15);
    /* 5 bins of 18 degrees: 6 at 0, 4 at 45 (bin 2) */
    CHECKM(ab[0] == 6 && ab[1] == 0 && ab[2] == 4 && ab[3] == 0 && ab[4] == 0, "%zu %zu %zu %zu %zu",
           ab[0], ab[1], ab[2], ab[3], ab[4]);
    /* 4 bins over [0, 2.83]: 2 m falls in bin 2, the longest edge in the last */
    CHECKM(lb[0] == 0 && lb[1] == 0 && lb[2] == 7 && lb[3] == 1, "%zu %zu %zu %zu", lb[0], lb[1], lb[2], lb[3]);
    for (i = 0; i < 5; ++i) sum += ab[i];
    CHECK(sum == st.pair_count);
    /* explicit ranges: lengths over [0, 5] in 2 bins; angles over [0, 30] in 3 bins (45 clamps) */
    CHECK(psimp_partition_histograms(&p, ab, 3, 30.0, lb2, 2, 5.0, NULL, &st) == PSIMP_OK);
    CHECK(lb2[0] == 7 && lb2[1] == 1);
    CHECK(ab[0] == 6 && ab[1] == 0 && ab[2] == 4);
    /* NULL bins with zero counts, NULL out */
    CHECK(psimp_partition_histograms(&p, NULL, 0, 0.0, NULL, 0, 0.0, NULL, NULL) == PSIMP_OK);
    CHECK(psimp_partition_histograms(&p, NULL, 3, 0.0, NULL, 0, 0.0, NULL, &st) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(st.pair_count == 0);
    CHECK(psimp_partition_histograms(&p, ab, 3, -1.0, NULL, 0, 0.0, NULL, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_partition_histograms(NULL, ab, 3, 0.0, NULL, 0, 0.0, NULL, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
}

static void test_histograms_grid(void)
{
    grid g;
    psimp_partition_stats st;
    size_t ab[18], lb[20], sa = 0, sl = 0, diag = 0, extra = 0;
    int i, j, C = 7, R = 5;
    grid_make(&g, C, R, 548875.0, 4176972.0, 0);
    CHECK(psimp_partition_check(&g.p, 0.0, NULL) == PSIMP_OK);
    CHECK(psimp_partition_histograms(&g.p, ab, 18, 0.0, lb, 20, 0.0, NULL, &st) == PSIMP_OK);
    /* every interior grid vertex has exactly one pair, orthogonal; box sides do not count */
    CHECK(st.pair_count == (size_t)((C - 1) * (R - 1)) && st.orthogonal_count == st.pair_count);
    CHECK(st.edge_count == (size_t)(R * (C + 1) + C * (R + 1)));
    CHECK(st.edge_count == psimp_partition_edge_count(&g.p));
    CHECK(ab[0] == st.pair_count);
    for (i = 0; i < 20; ++i) sl += lb[i];
    CHECK(sl == st.edge_count);
    CHECK(st.orthogonal_count == psimp_partition_count_orthogonal(&g.p, PSIMP_ORTHOGONAL_DEGREES));
    grid_free(&g);

    grid_make(&g, C, R, -3.0, 2.0, 1);
    CHECK(psimp_partition_check(&g.p, 0.0, NULL) == PSIMP_OK);
    /* a diagonal adds one line at each of its ends: k - 1 more pairs where k non-box lines meet,
     * none orthogonal (no two diagonal cells share a corner when C = 7) */
    for (j = 0; j < R; ++j)
        for (i = 0; i < C; ++i)
            if ((i + j * C) % 3 == 1) {
                diag++;
                extra += (size_t)((i > 0) + (j > 0) + (i + 1 < C) + (j + 1 < R));
            }
    CHECK(psimp_partition_histograms(&g.p, ab, 18, 0.0, lb, 20, 0.0, NULL, &st) == PSIMP_OK);
    CHECK(st.edge_count == (size_t)(R * (C + 1) + C * (R + 1)) + diag);
    CHECK(st.edge_count == psimp_partition_edge_count(&g.p));
    CHECKM(st.pair_count == (size_t)((C - 1) * (R - 1)) + extra, "%zu", st.pair_count);
    CHECK(st.orthogonal_count == (size_t)((C - 1) * (R - 1)));
    CHECK(st.orthogonal_count == psimp_partition_count_orthogonal(&g.p, PSIMP_ORTHOGONAL_DEGREES));
    for (i = 0; i < 18; ++i) sa += ab[i];
    sl = 0;
    for (i = 0; i < 20; ++i) sl += lb[i];
    CHECK(sa == st.pair_count && sl == st.edge_count);
    CHECK(ab[0] == st.orthogonal_count);
    CHECK(lb[19] >= 1); /* the longest edge is in the last bin */
    grid_free(&g);
}

static void test_partition_svg(void)
{
    psimp_partition p = hand_partition();
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    o.draw_segments = 1;
    o.title = "hand partition";
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_OK);
    CHECK(well_formed(&m));
    CHECKM(count_str(m.data, "<polygon") == 3, "%zu", count_str(m.data, "<polygon"));
    CHECK(strstr(m.data, "stroke=\"#d62728\"") != NULL); /* the segments */
    CHECK(strstr(m.data, "hand partition") != NULL);
    CHECK(strstr(m.data, "orthogonal pairs 0 of 1") != NULL);
    CHECK(strstr(m.data, "edges 8") != NULL && strstr(m.data, "faces 3") != NULL);
    CHECK(strstr(m.data, "segments 2") != NULL);
    {   /* y flips: F0 starts at world (0, 0), its last point is (0, 2), higher on the page */
        const char *q = strstr(m.data, "points=\"");
        double x0 = 0, y0 = 0, x1 = 0, y1 = 0, x3 = 0, y3 = 0, x4 = 0, y4 = 0;
        CHECK(q && sscanf(q + 8, "%lf,%lf %lf,%lf %lf,%lf %lf,%lf", &x0, &y0, &x1, &y1, &x3, &y3, &x4, &y4) == 8);
        CHECK(y0 > y4 && fabs(x0 - x4) < 1e-9 && x1 > x0);
        CHECK(fabs((x1 - x0) - (y0 - y4)) < 0.02); /* the squares stay square */
    }
    mem_free(&m);
    o.draw_segments = 0;
    o.draw_histograms = 0;
    o.draw_counts = 0;
    o.title = NULL;
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_OK);
    CHECK(well_formed(&m));
    CHECK(count_str(m.data, "<polygon") == 3);
    CHECK(count_str(m.data, "<text") == 0);
    CHECK(strstr(m.data, "#d62728") == NULL);
    /* 800 wide, box 4 x 2: drawing 800 - 2 pad wide and half as high */
    CHECK(strstr(m.data, "width=\"800\"") != NULL);
    CHECK(fabs(psimp_svg_partition_height(&p, &o, 800.0) - floor(2 * 0.8 * 13 + (800 - 2 * 0.8 * 13) * 0.5 + 0.999)) < 1e-9);
    mem_free(&m);
    CHECK(psimp_svg_partition(&p, NULL, mem_write, &m) == PSIMP_OK);
    CHECK(well_formed(&m));
    mem_free(&m);
}

/* The fill colour of the i-th polygon. */
static int polygon_fill(const char *s, int i, char out[8])
{
    for (; (s = strstr(s, "<polygon fill=\"")) != NULL; s += 15)
        if (i-- == 0) { memcpy(out, s + 15, 7); out[7] = '\0'; return 1; }
    return 0;
}

static void test_colours(void)
{
    psimp_partition p = hand_partition();
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    char c0[8], c1[8], c2[8];
    double values[3] = {0.0, 1.0, 0.0};
    grid g;
    size_t f, k;
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_OK);
    CHECK(polygon_fill(m.data, 0, c0) && polygon_fill(m.data, 1, c1) && polygon_fill(m.data, 2, c2));
    CHECK(strcmp(c0, c1) != 0 && strcmp(c1, c2) != 0); /* F1 touches F0 and F2 */
    mem_free(&m);
    values[2] = sqrt(-1.0);
    o.face_values = values;
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_OK);
    CHECK(polygon_fill(m.data, 0, c0) && polygon_fill(m.data, 1, c1) && polygon_fill(m.data, 2, c2));
    CHECK(strcmp(c0, "#ffffff") == 0 && strcmp(c1, "#d73027") == 0 && strcmp(c2, "#cccccc") == 0);
    CHECK(well_formed(&m));
    mem_free(&m);
    /* on a grid every pair of neighbours differs */
    grid_make(&g, 9, 6, 0.0, 0.0, 1);
    o.face_values = NULL;
    CHECK(psimp_svg_partition(&g.p, &o, mem_write, &m) == PSIMP_OK);
    CHECK(count_str(m.data, "<polygon") == g.p.face_count);
    for (f = 0; f < g.p.face_count; ++f)
        for (k = 0; k < g.p.faces[f].count; ++k) {
            psimp_index t = g.p.halfedges[g.p.faces[f].first + k].twin;
            if (t == PSIMP_NONE) continue;
            CHECK(polygon_fill(m.data, (int)f, c0) && polygon_fill(m.data, (int)g.p.halfedges[t].face, c1));
            CHECKM(strcmp(c0, c1) != 0, "faces %zu and %u share %s", f, (unsigned)g.p.halfedges[t].face, c0);
        }
    mem_free(&m);
    grid_free(&g);
}

static void test_title_escape(void)
{
    psimp_partition p = hand_partition();
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    psimp_svg_writer w;
    o.title = "a<b & \"c\" > 'd'\n\x01z";
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_OK);
    CHECK(strstr(m.data, "a&lt;b &amp; &quot;c&quot; &gt; &apos;d&apos;  z") != NULL);
    CHECK(strstr(m.data, "a<b") == NULL && strstr(m.data, "\"c\"") == NULL);
    CHECK(well_formed(&m));
    mem_free(&m);
    CHECK(psimp_svg_begin(&w, mem_write, &m, 100, 50) == PSIMP_OK);
    CHECK(psimp_svg_text(&w, 5, 20, 0, "x</text><script>") == PSIMP_OK);
    CHECK(psimp_svg_end(&w) == PSIMP_OK);
    CHECK(strstr(m.data, "<script") == NULL && strstr(m.data, "x&lt;/text&gt;&lt;script&gt;") != NULL);
    CHECK(strstr(m.data, "font-size=\"12\"") != NULL);
    CHECK(well_formed(&m));
    mem_free(&m);
}

static void test_determinism(void)
{
    grid g;
    psimp_svg_options o = psimp_svg_options_default();
    membuf a = mem_make(), b = mem_make();
    grid_make(&g, 12, 8, 548875.0, 4176972.0, 1);
    o.draw_segments = 1;
    o.title = "determinism";
    CHECK(psimp_svg_partition(&g.p, &o, mem_write, &a) == PSIMP_OK);
    CHECK(psimp_svg_partition(&g.p, &o, mem_write, &b) == PSIMP_OK);
    CHECK(a.size == b.size && a.size > 0 && memcmp(a.data, b.data, a.size) == 0);
    CHECK(well_formed(&a));
    CHECK(count_str(a.data, "<polygon") == g.p.face_count);
    CHECK(a.calls > 1); /* output larger than the writer's buffer came in several pieces */
    mem_free(&a); mem_free(&b);
    grid_free(&g);
}

/* ---- meshes ---- */
static double cube_pos[24] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
static psimp_index cube_idx[24] = {
    0, 3, 2, 1,   /* bottom, normal -z */
    4, 5, 6, 7,   /* top, +z */
    0, 1, 5, 4,   /* -y */
    1, 2, 6, 5,   /* +x */
    2, 3, 7, 6,   /* +y */
    3, 0, 4, 7};  /* -x */
static psimp_index cube_off[7] = {0, 4, 8, 12, 16, 20, 24};
static psimp_index cube_group[6] = {2, 0, 1, 1, 1, 1};
static psimp_mesh_group cube_groups[3];

static psimp_mesh cube_mesh(void)
{
    psimp_mesh m;
    memset(&m, 0, sizeof(m));
    memset(cube_groups, 0, sizeof(cube_groups));
    strcpy(cube_groups[0].name, "roof"); cube_groups[0].kind = PSIMP_SURFACE_ROOF;
    strcpy(cube_groups[1].name, "wall"); cube_groups[1].kind = PSIMP_SURFACE_WALL;
    strcpy(cube_groups[2].name, "ground"); cube_groups[2].kind = PSIMP_SURFACE_GROUND;
    m.vertex_count = 8; m.positions = cube_pos;
    m.face_count = 6; m.face_offsets = cube_off; m.face_indices = cube_idx;
    m.face_group = cube_group; m.group_count = 3; m.groups = cube_groups;
    return m;
}

static int hex2(const char *h)
{
    int v = 0, i;
    for (i = 0; i < 2; ++i) v = 16 * v + (h[i] <= '9' ? h[i] - '0' : h[i] - 'a' + 10);
    return v;
}

static void test_mesh_cube(void)
{
    psimp_mesh c = cube_mesh();
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    char fill[8];
    /* default view (azimuth -60, elevation 35): top, -y and +x faces are visible */
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_OK);
    CHECK(well_formed(&m));
    CHECKM(count_str(m.data, "<polygon") == 3, "%zu", count_str(m.data, "<polygon"));
    CHECK(strstr(m.data, "faces 6 (roof 1, wall 4, ground 1)") != NULL);
    CHECK(strstr(m.data, "drawn 3") != NULL);
    {   /* one red-brown roof, two grey walls */
        int i, roofs = 0;
        for (i = 0; i < 3; ++i)
            if (polygon_fill(m.data, i, fill) && hex2(fill + 1) > hex2(fill + 3) + 40) roofs++;
        CHECK(roofs == 1);
    }
    mem_free(&m);
    o.draw_backfaces = 1;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_OK);
    CHECK(count_str(m.data, "<polygon") == 6);
    CHECK(well_formed(&m));
    mem_free(&m);
    /* straight down: only the roof faces the viewer (the walls are edge-on, culled) */
    o.draw_backfaces = 0;
    o.elevation_degrees = 90.0;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_OK);
    CHECK(count_str(m.data, "<polygon") == 1);
    mem_free(&m);
    /* no groups: drawn with the neutral colour */
    c.face_group = NULL;
    o.elevation_degrees = 20.0;
    o.azimuth_degrees = 135.0; /* from the north-west: top, -x and +y */
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_OK);
    CHECK(count_str(m.data, "<polygon") == 3);
    CHECK(strstr(m.data, "other 6") != NULL);
    CHECK(well_formed(&m));
    mem_free(&m);
}

/* Painter's order: a cube far behind (all "wall", grey) is painted before a near one (all
 * "roof", red-brown). */
static void test_mesh_painter(void)
{
    double pos[48];
    psimp_index idx[48], off[13], grp[12];
    psimp_mesh_group groups[2];
    psimp_mesh c;
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    char fill[8];
    int i;
    memset(&c, 0, sizeof(c));
    memset(groups, 0, sizeof(groups));
    groups[0].kind = PSIMP_SURFACE_ROOF;
    groups[1].kind = PSIMP_SURFACE_WALL;
    for (i = 0; i < 24; ++i) { pos[i] = cube_pos[i]; pos[24 + i] = cube_pos[i] + (i % 3 == 0 ? -3.0 : i % 3 == 1 ? 5.0 : 0.0); }
    for (i = 0; i < 24; ++i) { idx[i] = cube_idx[i]; idx[24 + i] = cube_idx[i] + 8; }
    for (i = 0; i <= 12; ++i) off[i] = (psimp_index)(4 * i);
    for (i = 0; i < 12; ++i) grp[i] = i < 6 ? 0 : 1;
    c.vertex_count = 16; c.positions = pos; c.face_count = 12; c.face_offsets = off; c.face_indices = idx;
    c.face_group = grp; c.group_count = 2; c.groups = groups;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_OK);
    CHECK(count_str(m.data, "<polygon") == 6);
    for (i = 0; i < 6; ++i) {
        int red;
        CHECK(polygon_fill(m.data, i, fill));
        red = hex2(fill + 1) > hex2(fill + 3) + 40;
        CHECKM(red == (i >= 3), "polygon %d %s", i, fill);
    }
    mem_free(&m);
}

/* UTM-sized coordinates draw exactly like the same mesh near 0 (the view is centred first). */
static void test_mesh_utm(void)
{
    psimp_mesh c = cube_mesh();
    psimp_svg_options o = psimp_svg_options_default();
    membuf a = mem_make(), b = mem_make();
    double pos[24];
    int i;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &a) == PSIMP_OK);
    for (i = 0; i < 24; ++i) pos[i] = cube_pos[i] + (i % 3 == 0 ? 548875.0 : i % 3 == 1 ? 4176972.0 : 35.0);
    c.positions = pos;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &b) == PSIMP_OK);
    CHECK(a.size == b.size && memcmp(a.data, b.data, a.size) == 0);
    CHECK(psimp_svg_mesh_height(&c, &o, 0.0) > 100.0);
    mem_free(&a); mem_free(&b);
}

static void test_mesh_invalid(void)
{
    psimp_mesh c = cube_mesh();
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    psimp_index bad_group[6] = {2, 0, 1, 1, 1, 7};
    psimp_index bad_idx[24];
    double pos[24];
    memcpy(bad_idx, cube_idx, sizeof(bad_idx));
    bad_idx[5] = 8;
    c.face_indices = bad_idx;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    c.face_indices = cube_idx;
    c.face_group = bad_group;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    c.face_group = cube_group;
    memcpy(pos, cube_pos, sizeof(pos));
    pos[7] = sqrt(-1.0);
    c.positions = pos;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_ERR_NONFINITE);
    CHECK(m.size == 0 && m.calls == 0);
    CHECK(psimp_svg_mesh(NULL, &o, mem_write, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_svg_mesh(&c, &o, NULL, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_svg_mesh_height(&c, &o, 100) == 0.0);
    /* an empty mesh is a valid (empty) picture */
    memset(&c, 0, sizeof(c));
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_OK);
    CHECK(well_formed(&m) && count_str(m.data, "<polygon") == 0);
    mem_free(&m);
}

static void test_partition_invalid(void)
{
    psimp_partition p = hand_partition(), z;
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    psimp_svg_writer w;
    hp_halfedges[3].origin = 6;
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    hp_halfedges[3].origin = 5;
    hp_halfedges[3].twin = 10;
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    hp_halfedges[3].twin = PSIMP_NONE;
    hp_faces[2].count = 4;
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    hp_faces[2].count = 3;
    hp_vertices[2].x = sqrt(-1.0);
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_ERR_NONFINITE);
    hp_vertices[2].x = 1.0;
    CHECK(m.calls == 0);
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_OK);
    mem_free(&m);
    /* a failed panel writes nothing, the document stays usable */
    CHECK(psimp_svg_begin(&w, mem_write, &m, 200, 200) == PSIMP_OK);
    hp_halfedges[0].line = 99;
    CHECK(psimp_svg_partition_at(&w, &p, 0, 0, 200, 200, &o) == PSIMP_ERR_INVALID_ARGUMENT);
    hp_halfedges[0].line = 0;
    CHECK(psimp_svg_partition_at(&w, &p, 0, 0, 200, 0, &o) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_svg_end(&w) == PSIMP_OK);
    CHECK(well_formed(&m) && count_str(m.data, "<polygon") == 0);
    mem_free(&m);
    /* a zeroed partition: an empty picture */
    memset(&z, 0, sizeof(z));
    z.frame.scale = 1.0;
    CHECK(psimp_svg_partition(&z, &o, mem_write, &m) == PSIMP_OK);
    CHECK(well_formed(&m) && strstr(m.data, "orthogonal pairs 0 of 0") != NULL);
    mem_free(&m);
    z.frame.scale = 0.0;
    CHECK(psimp_svg_partition(&z, &o, mem_write, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    memset(&w, 0, sizeof(w)); /* never begun */
    CHECK(psimp_svg_partition_at(&w, &p, 0, 0, 10, 10, &o) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_svg_end(&w) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_svg_begin(&w, NULL, &m, 10, 10) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_svg_text(&w, 0, 0, 0, "x") == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_svg_end(&w) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(m.calls == 0);
}

static void test_compose(void)
{
    psimp_partition p = hand_partition();
    psimp_mesh c = cube_mesh();
    psimp_svg_options o = psimp_svg_options_default();
    psimp_svg_writer w;
    membuf m = mem_make();
    double vals[3] = {0.2, 0.9, 0.5};
    CHECK(psimp_svg_begin(&w, mem_write, &m, 900, 400) == PSIMP_OK);
    o.title = "left";
    CHECK(psimp_svg_partition_at(&w, &p, 0, 0, 300, 400, &o) == PSIMP_OK);
    o.title = "middle";
    o.face_values = vals;
    o.draw_histograms = 0;
    CHECK(psimp_svg_partition_at(&w, &p, 300, 0, 300, 200, &o) == PSIMP_OK);
    o.face_values = NULL;
    o.title = "cube";
    CHECK(psimp_svg_mesh_at(&w, &c, 600, 0, 300, 400, &o) == PSIMP_OK);
    CHECK(psimp_svg_text(&w, 10, 390, 14, "lambda_1 = 0.1") == PSIMP_OK);
    CHECK(psimp_svg_end(&w) == PSIMP_OK);
    CHECK(well_formed(&m));
    CHECK(count_str(m.data, "<polygon") == 3 + 3 + 3);
    CHECK(count_str(m.data, "<svg") == 1 && count_str(m.data, "</svg>") == 1);
    CHECK(strstr(m.data, "lambda_1 = 0.1") && strstr(m.data, ">left<") && strstr(m.data, ">cube<"));
    mem_free(&m);
}

static void test_write_failure(void)
{
    grid g;
    psimp_mesh c = cube_mesh();
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    long calls, k;
    grid_make(&g, 6, 4, 0.0, 0.0, 1);
    o.draw_segments = 1;
    CHECK(psimp_svg_partition(&g.p, &o, mem_write, &m) == PSIMP_OK);
    calls = m.calls;
    CHECK(calls >= 3);
    for (k = 0; k < calls; ++k) {
        membuf f = mem_make();
        f.fail_at = k;
        CHECKM(psimp_svg_partition(&g.p, &o, mem_write, &f) == PSIMP_ERR_IO, "failing write %ld", k);
        CHECK(f.calls == k + 1); /* nothing written after the failure */
        mem_free(&f);
    }
    mem_free(&m);
    m.fail_at = 0;
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_ERR_IO);
    mem_free(&m);
    grid_free(&g);
}

static int cancel_progress(void *user, const char *stage, double fraction)
{
    (void)fraction;
    ++*(int *)user;
    return strcmp(stage, "svg") == 0;
}

static void test_cancel(void)
{
    psimp_partition p = hand_partition();
    psimp_mesh c = cube_mesh();
    psimp_svg_options o = psimp_svg_options_default();
    membuf m = mem_make();
    int called = 0;
    o.progress = cancel_progress;
    o.progress_user = &called;
    CHECK(psimp_svg_partition(&p, &o, mem_write, &m) == PSIMP_ERR_CANCELLED);
    CHECK(psimp_svg_mesh(&c, &o, mem_write, &m) == PSIMP_ERR_CANCELLED);
    CHECK(called == 2 && m.calls == 0);
}

/* one picture into a fresh buffer; on failure nothing may have been written */
static psimp_result fi_partition(const psimp_partition *p, const psimp_svg_options *o)
{
    membuf m = mem_make();
    psimp_result r = psimp_svg_partition(p, o, mem_write, &m);
    if (r != PSIMP_OK) CHECK(m.calls == 0);
    else CHECK(well_formed(&m));
    mem_free(&m);
    return r;
}
static psimp_result fi_mesh(const psimp_mesh *c, const psimp_svg_options *o)
{
    membuf m = mem_make();
    psimp_result r = psimp_svg_mesh(c, o, mem_write, &m);
    if (r != PSIMP_OK) CHECK(m.calls == 0);
    mem_free(&m);
    return r;
}
static psimp_result fi_compose(const psimp_partition *p, const psimp_mesh *c, const psimp_svg_options *o)
{
    membuf m = mem_make();
    psimp_svg_writer w;
    psimp_result r = psimp_svg_begin(&w, mem_write, &m, 400, 400);
    if (r == PSIMP_OK) r = psimp_svg_partition_at(&w, p, 0, 0, 200, 400, o);
    if (r == PSIMP_OK) r = psimp_svg_mesh_at(&w, c, 200, 0, 200, 400, o);
    if (r == PSIMP_OK) r = psimp_svg_end(&w);
    mem_free(&m);
    return r;
}

static void test_fault_injection(void)
{
    grid g;
    psimp_mesh c = cube_mesh();
    psimp_svg_options o = psimp_svg_options_default();
    psimp_result res;
    size_t ab[18], lb[20];
    grid_make(&g, 5, 4, 10.0, 10.0, 1);
    o.draw_segments = 1;
    FAULT_INJECT(res, res = fi_partition(&g.p, &o));
    FAULT_INJECT(res, res = psimp_partition_histograms(&g.p, ab, 18, 0.0, lb, 20, 0.0, NULL, NULL));
    FAULT_INJECT(res, res = fi_mesh(&c, &o));
    FAULT_INJECT(res, res = fi_compose(&g.p, &c, &o));
    grid_free(&g);
}

#ifndef POLYSIMP_NO_STDIO
static void test_save(void)
{
    psimp_partition p = hand_partition();
    psimp_mesh c = cube_mesh();
    const char *path = "test_svg_tmp.svg";
    FILE *f;
    char head[5] = {0};
    CHECK(psimp_svg_partition_save(path, &p, NULL) == PSIMP_OK);
    f = fopen(path, "rb");
    CHECK(f != NULL);
    if (f) { CHECK(fread(head, 1, 4, f) == 4); fclose(f); }
    CHECK(strcmp(head, "<svg") == 0);
    CHECK(psimp_svg_mesh_save(path, &c, NULL) == PSIMP_OK);
    remove(path);
    CHECK(psimp_svg_partition_save("no-such-directory/x/y.svg", &p, NULL) == PSIMP_ERR_IO);
    CHECK(psimp_svg_mesh_save("no-such-directory/x/y.svg", &c, NULL) == PSIMP_ERR_IO);
}
#endif

int main(void)
{
    RUN(test_number_format);
    RUN(test_histograms_hand);
    RUN(test_histograms_grid);
    RUN(test_partition_svg);
    RUN(test_colours);
    RUN(test_title_escape);
    RUN(test_determinism);
    RUN(test_mesh_cube);
    RUN(test_mesh_painter);
    RUN(test_mesh_utm);
    RUN(test_mesh_invalid);
    RUN(test_partition_invalid);
    RUN(test_compose);
    RUN(test_write_failure);
    RUN(test_cancel);
    RUN(test_fault_injection);
#ifndef POLYSIMP_NO_STDIO
    RUN(test_save);
#endif
    return TEST_END();
}
