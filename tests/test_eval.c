/* tests/test_eval.c - examples/psimp_eval.h: exact point-to-mesh distances and their RMS, the
 * roof area without points, buildings and valid solids, group names, an OBJ round trip.
 * Every mesh and cloud is made here. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_eval.h"

/* ---- a small mesh builder ---- */
#define MB_V 4096
#define MB_C 16384
#define MB_F 1024
typedef struct mb {
    double pos[3 * MB_V];
    psimp_index off[MB_F + 1], idx[MB_C], fg[MB_F];
    psimp_mesh_group groups[16];
    size_t nv, nf, ng;
} mb;
static mb g_mb;

static void mb_reset(mb *b) { b->nv = b->nf = b->ng = 0; b->off[0] = 0; }
static psimp_index mb_v(mb *b, double x, double y, double z)
{
    b->pos[3 * b->nv] = x; b->pos[3 * b->nv + 1] = y; b->pos[3 * b->nv + 2] = z;
    return (psimp_index)b->nv++;
}
/* A group: named kind/building given, or (named_only) kind NONE and no building, as OBJ reads. */
static psimp_index mb_group(mb *b, const char *name, int kind, psimp_index building, int named_only)
{
    psimp_mesh_group *g = &b->groups[b->ng];
    memset(g, 0, sizeof(*g));
    strncpy(g->name, name, sizeof g->name - 1);
    g->kind = named_only ? PSIMP_SURFACE_NONE : kind;
    g->building = named_only ? PSIMP_NONE : building;
    return (psimp_index)b->ng++;
}
static void mb_face(mb *b, psimp_index group, size_t n, const psimp_index *v)
{
    size_t i, s = b->off[b->nf];
    for (i = 0; i < n; ++i) b->idx[s + i] = v[i];
    b->fg[b->nf] = group;
    b->off[b->nf + 1] = (psimp_index)(s + n);
    b->nf++;
}
static psimp_mesh mb_mesh(mb *b)
{
    psimp_mesh m;
    memset(&m, 0, sizeof m);
    m.vertex_count = b->nv; m.positions = b->pos;
    m.face_count = b->nf; m.face_offsets = b->off; m.face_indices = b->idx;
    m.face_group = b->ng ? b->fg : NULL;
    m.group_count = b->ng; m.groups = b->ng ? b->groups : NULL;
    return m;
}

/* The box [x0, x0 + s] x [y0, y0 + s] x [0, h] as building `id`: faces counter-clockwise from
 * outside; skip_top leaves the roof out (an open box); flip reverses every face. */
static void mb_box(mb *b, double x0, double y0, double s, double h, psimp_index id, int skip_top, int flip,
                   int named_only)
{
    char name[64];
    psimp_index v[8], gr, gw, gg, q[4];
    static const int faces[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
    int f, k;
    v[0] = mb_v(b, x0, y0, 0); v[1] = mb_v(b, x0 + s, y0, 0); v[2] = mb_v(b, x0 + s, y0 + s, 0); v[3] = mb_v(b, x0, y0 + s, 0);
    v[4] = mb_v(b, x0, y0, h); v[5] = mb_v(b, x0 + s, y0, h); v[6] = mb_v(b, x0 + s, y0 + s, h); v[7] = mb_v(b, x0, y0 + s, h);
    snprintf(name, sizeof name, "building_%u_roof", (unsigned)id); gr = mb_group(b, name, PSIMP_SURFACE_ROOF, id, named_only);
    snprintf(name, sizeof name, "building_%u_wall", (unsigned)id); gw = mb_group(b, name, PSIMP_SURFACE_WALL, id, named_only);
    snprintf(name, sizeof name, "building_%u_ground", (unsigned)id); gg = mb_group(b, name, PSIMP_SURFACE_GROUND, id, named_only);
    for (f = 0; f < 6; ++f) {
        if (f == 1 && skip_top) continue;
        for (k = 0; k < 4; ++k) q[k] = v[faces[f][flip ? 3 - k : k]];
        mb_face(b, f == 0 ? gg : (f == 1 ? gr : gw), 4, q);
    }
}

static psimp_pointcloud make_cloud(size_t n, double *xyz, uint8_t *cls)
{
    psimp_pointcloud c;
    memset(&c, 0, sizeof c);
    c.count = n; c.xyz = xyz; c.classification = cls;
    return c;
}

static int near_eq(double a, double b, double tol) { return fabs(a - b) <= tol; }

/* ---- distances ---- */

static void test_cube_distances(void)
{
    /* point, distance to the unit cube's surface, class */
    static const double pts[8][5] = {
        {0.5, 0.5, 1.3, 0.3, 6}, {0.5, 0.5, 0.5, 0.5, 6}, {2.0, 0.5, 0.5, 1.0, 6}, {0.5, 0.5, 1.0625, 0.0625, 6},
        {2.0, 2.0, 2.0, 1.7320508075688772, 2}, {1.5, 1.5, 0.5, 0.70710678118654752, 2}, {0.2, 0.9, 0.0, 0.0, 2},
        {0.3, 0.3, -0.08, 0.08, 1}};
    double xyz[24];
    uint8_t cls[8];
    psimp_mesh m;
    psimp_pointcloud c;
    psimp_eval_report r;
    psimp_eval_index ix;
    size_t i, face;
    double b2 = 0.0, g2 = 0.0, a2 = 0.0;
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 1, 1, 0, 0, 0, 0);
    m = mb_mesh(&g_mb);
    for (i = 0; i < 8; ++i) {
        xyz[3 * i] = pts[i][0]; xyz[3 * i + 1] = pts[i][1]; xyz[3 * i + 2] = pts[i][2];
        cls[i] = (uint8_t)pts[i][4];
        if (cls[i] == 6) b2 += pts[i][3] * pts[i][3];
        if (cls[i] == 2) g2 += pts[i][3] * pts[i][3];
        a2 += pts[i][3] * pts[i][3];
    }
    CHECK(psimp_eval_index_build(&m, &ix) == PSIMP_OK);
    for (i = 0; i < 8; ++i) {
        double d = psimp_eval_index_distance(&ix, xyz + 3 * i, &face);
        CHECKM(near_eq(d, pts[i][3], 1e-12), "point %lu: %.17g, expected %.17g", (unsigned long)i, d, pts[i][3]);
    }
    psimp_eval_index_distance(&ix, xyz, &face);
    CHECK(face == 1); /* the roof, the second face mb_box makes */
    psimp_eval_index_free(&ix);
    c = make_cloud(8, xyz, cls);
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_OK);
    CHECK(r.classified == 1);
    CHECK(r.building.count == 4 && r.ground.count == 3 && r.all.count == 8);
    CHECKM(near_eq(r.building.rms, sqrt(b2 / 4.0), 1e-12), "building RMS %.17g", r.building.rms);
    CHECKM(near_eq(r.ground.rms, sqrt(g2 / 3.0), 1e-12), "ground RMS %.17g", r.ground.rms);
    CHECK(near_eq(r.all.rms, sqrt(a2 / 8.0), 1e-12));
    CHECK(near_eq(r.building.mean, (0.3 + 0.5 + 1.0 + 0.0625) / 4.0, 1e-12));
    CHECK(near_eq(r.building.max, 1.0, 1e-12));
    CHECK(near_eq(r.building.within_fraction, 0.25, 1e-15)); /* 0.0625 only */
    CHECK(near_eq(r.ground.within_fraction, 1.0 / 3.0, 1e-15));
    CHECK(near_eq(r.all.within_fraction, 3.0 / 8.0, 1e-15));
    CHECK(r.faces == 6 && r.roof_faces == 1 && r.wall_faces == 4 && r.ground_faces == 1 && r.other_faces == 0);
    CHECK(r.buildings == 1 && r.valid_solids == 1 && r.building_faces == 6);
    CHECK(near_eq(r.faces_per_building, 6.0, 0.0) && near_eq(r.roof_faces_per_building, 1.0, 0.0));
    CHECK(near_eq(r.roof_area, 1.0, 1e-12));
    CHECK(r.groups_from_names == 0);
}

/* A non-convex L face (the notch is outside) and a tilted triangle. */
static void test_nonconvex_and_tilted(void)
{
    static const double L[6][2] = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
    psimp_index v[6];
    psimp_mesh m;
    psimp_eval_index ix;
    double p[3];
    size_t i, face;
    mb_reset(&g_mb);
    for (i = 0; i < 6; ++i) v[i] = mb_v(&g_mb, L[i][0], L[i][1], 0.0);
    mb_face(&g_mb, 0, 6, v);
    v[0] = mb_v(&g_mb, 11, 0, 0); v[1] = mb_v(&g_mb, 10, 1, 0); v[2] = mb_v(&g_mb, 10, 0, 1);
    mb_face(&g_mb, 0, 3, v);
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_index_build(&m, &ix) == PSIMP_OK);
    p[0] = 1.5; p[1] = 1.5; p[2] = 0.3; /* above the notch: the corner (1, 1) and its sides are 0.5 away */
    CHECK(near_eq(psimp_eval_index_distance(&ix, p, &face), sqrt(0.25 + 0.09), 1e-12) && face == 0);
    p[0] = 0.5; p[1] = 1.5; p[2] = -0.3; /* below the L's arm */
    CHECK(near_eq(psimp_eval_index_distance(&ix, p, NULL), 0.3, 1e-12));
    p[0] = 3.0; p[1] = 3.0; p[2] = 0.0; /* beyond the corner (2, 1): sqrt(1 + 4); (1, 2): sqrt(4 + 1) */
    CHECK(near_eq(psimp_eval_index_distance(&ix, p, NULL), sqrt(5.0), 1e-12));
    /* plane x + y + z = 11 through the triangle: (11, 1, 1) projects onto its centroid */
    p[0] = 11.0; p[1] = 1.0; p[2] = 1.0;
    CHECK(near_eq(psimp_eval_index_distance(&ix, p, &face), 2.0 / sqrt(3.0), 1e-12) && face == 1);
    /* beyond the vertex (11, 0, 0) along the x axis */
    p[0] = 12.0; p[1] = 0.0; p[2] = 0.0;
    CHECK(near_eq(psimp_eval_index_distance(&ix, p, NULL), 1.0, 1e-12));
    psimp_eval_index_free(&ix);
}

/* Independent reference: distance of p to a planar polygon (Newell plane through vertex 0,
 * projection, even-odd test, sides in 3D). */
static double ref_distance(const double *pos, const psimp_index *v, size_t n, const double *p)
{
    double N[3] = {0, 0, 0}, len, h, q[3], best = HUGE_VAL, ax[3], ay[3];
    size_t i, j;
    int in = 0, k;
    for (i = 0; i < n; ++i) {
        const double *a = pos + 3 * v[i], *b = pos + 3 * v[(i + 1) % n];
        N[0] += (a[1] - b[1]) * (a[2] + b[2]);
        N[1] += (a[2] - b[2]) * (a[0] + b[0]);
        N[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    len = sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2]);
    for (k = 0; k < 3; ++k) N[k] /= len;
    h = 0.0;
    for (k = 0; k < 3; ++k) h += (p[k] - pos[3 * v[0] + k]) * N[k];
    for (k = 0; k < 3; ++k) q[k] = p[k] - h * N[k];
    /* in-plane axes: the first side, and N x it */
    for (k = 0; k < 3; ++k) ax[k] = pos[3 * v[1] + k] - pos[3 * v[0] + k];
    len = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
    for (k = 0; k < 3; ++k) ax[k] /= len;
    ay[0] = N[1] * ax[2] - N[2] * ax[1]; ay[1] = N[2] * ax[0] - N[0] * ax[2]; ay[2] = N[0] * ax[1] - N[1] * ax[0];
    for (i = 0, j = n - 1; i < n; j = i++) {
        double xi = 0, yi = 0, xj = 0, yj = 0, qx = 0, qy = 0;
        for (k = 0; k < 3; ++k) {
            xi += (pos[3 * v[i] + k] - pos[3 * v[0] + k]) * ax[k]; yi += (pos[3 * v[i] + k] - pos[3 * v[0] + k]) * ay[k];
            xj += (pos[3 * v[j] + k] - pos[3 * v[0] + k]) * ax[k]; yj += (pos[3 * v[j] + k] - pos[3 * v[0] + k]) * ay[k];
            qx += (q[k] - pos[3 * v[0] + k]) * ax[k]; qy += (q[k] - pos[3 * v[0] + k]) * ay[k];
        }
        if ((yi > qy) != (yj > qy) && qx < (xj - xi) * (qy - yi) / (yj - yi) + xi) in = !in;
    }
    if (in) return fabs(h);
    for (i = 0; i < n; ++i) {
        const double *a = pos + 3 * v[i], *b = pos + 3 * v[(i + 1) % n];
        double e[3], w[3], ee = 0, we = 0, t, d2 = 0;
        for (k = 0; k < 3; ++k) { e[k] = b[k] - a[k]; w[k] = p[k] - a[k]; ee += e[k] * e[k]; we += e[k] * w[k]; }
        t = we / ee; t = t < 0 ? 0 : (t > 1 ? 1 : t);
        for (k = 0; k < 3; ++k) d2 += (w[k] - t * e[k]) * (w[k] - t * e[k]);
        if (d2 < best) best = d2;
    }
    return sqrt(best);
}

/* Star-shaped (so simple, mostly non-convex) polygons in random planes, from 3 to 700 sides, so
 * that both the plain faces and the gridded large ones are used; random points near them. */
static void test_index_matches_reference(void)
{
    psimp_mesh m;
    psimp_eval_index ix;
    size_t f, i, bad = 0, F = 60;
    double worst = 0.0;
    mb_reset(&g_mb);
    test_seed(77);
    for (f = 0; f < F; ++f) {
        psimp_index v[700];
        size_t n = f % 10 == 0 ? 200 + (size_t)(test_uniform() * 500.0) : 3 + (size_t)(test_uniform() * 40.0);
        double c[3], N[3], u[3], w[3], len, R = 1.0 + 4.0 * test_uniform(), ang = 0.0;
        int k;
        for (k = 0; k < 3; ++k) { c[k] = 30.0 * test_uniform(); N[k] = test_uniform() - 0.5; }
        if (f % 3 == 0) { N[0] = 0.0; N[1] = 0.0; N[2] = 1.0; } /* roofs and grounds */
        len = sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2]);
        for (k = 0; k < 3; ++k) N[k] /= len;
        u[0] = -N[1]; u[1] = N[0]; u[2] = 0.0;
        len = sqrt(u[0] * u[0] + u[1] * u[1]);
        if (len < 1e-3) { u[0] = 1.0; u[1] = 0.0; len = 1.0; }
        for (k = 0; k < 3; ++k) u[k] /= len;
        w[0] = N[1] * u[2] - N[2] * u[1]; w[1] = N[2] * u[0] - N[0] * u[2]; w[2] = N[0] * u[1] - N[1] * u[0];
        for (i = 0; i < n; ++i) {
            double r = R * (0.3 + 0.7 * test_uniform()), x, y;
            ang = 6.283185307179586 * ((double)i + 0.2 + 0.6 * test_uniform()) / (double)n;
            x = r * cos(ang); y = r * sin(ang);
            v[i] = mb_v(&g_mb, c[0] + x * u[0] + y * w[0], c[1] + x * u[1] + y * w[1], c[2] + x * u[2] + y * w[2]);
        }
        mb_face(&g_mb, 0, n, v);
    }
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_index_build(&m, &ix) == PSIMP_OK);
    CHECK(ix.accel_count >= 6); /* the 6 long ones, and those of 25 to 42 sides */
    for (i = 0; i < 3000; ++i) {
        double p[3], ref = HUGE_VAL, d, e;
        int k;
        for (k = 0; k < 3; ++k) p[k] = -3.0 + 36.0 * test_uniform();
        for (f = 0; f < F; ++f) {
            double r = ref_distance(g_mb.pos, g_mb.idx + g_mb.off[f], g_mb.off[f + 1] - g_mb.off[f], p);
            if (r < ref) ref = r;
        }
        d = psimp_eval_index_distance(&ix, p, NULL);
        e = fabs(d - ref);
        if (e > worst) worst = e;
        if (e > 1e-9) bad++;
    }
    CHECKM(bad == 0, "%lu of 3000 points off the reference, worst by %g", (unsigned long)bad, worst);
    psimp_eval_index_free(&ix);
}

/* ---- roof area without points ---- */

/* A 20 x 20 m roof (flat or sloped) over points on a 0.5 m lattice for x in [-2, 8]: farther
 * than 2 m from every point exactly where x > 10, half the roof. */
static void roof_half(int sloped, int named_only, double step)
{
    static double xyz[3 * 21 * 49];
    psimp_index v[4], g;
    psimp_mesh m;
    psimp_pointcloud c;
    psimp_eval_options o = psimp_eval_options_default();
    psimp_eval_report r;
    size_t n = 0;
    int i, j;
    double slope = sloped ? 0.5 : 0.0, area = 400.0 * sqrt(1.0 + slope * slope);
    for (i = 0; i <= 20; ++i)
        for (j = 0; j <= 48; ++j) {
            xyz[3 * n] = -2.0 + 0.5 * i; xyz[3 * n + 1] = -2.0 + 0.5 * j; xyz[3 * n + 2] = 5.0 + slope * xyz[3 * n];
            n++;
        }
    mb_reset(&g_mb);
    g = mb_group(&g_mb, "building_4_roof", PSIMP_SURFACE_ROOF, 4, named_only);
    v[0] = mb_v(&g_mb, 0, 0, 5); v[1] = mb_v(&g_mb, 20, 0, 5 + 20 * slope);
    v[2] = mb_v(&g_mb, 20, 20, 5 + 20 * slope); v[3] = mb_v(&g_mb, 0, 20, 5);
    mb_face(&g_mb, g, 4, v);
    m = mb_mesh(&g_mb);
    c = make_cloud(n, xyz, NULL);
    o.lattice_step = step;
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(r.roof_faces == 1 && r.buildings == 1 && r.valid_solids == 0);
    CHECK(r.groups_from_names == (size_t)named_only);
    CHECKM(near_eq(r.roof_area, area, 1e-9), "roof area %.17g", r.roof_area);
    CHECKM(near_eq(r.roof_uncovered_fraction, 0.5, 0.01), "fraction %.6f (slope %g, step %g)",
           r.roof_uncovered_fraction, slope, step);
    CHECK(near_eq(r.roof_area_uncovered, 0.5 * area, 0.01 * area));
    CHECK(r.classified == 0 && r.building.count == 0 && r.ground.count == 0 && r.all.count == n);
    /* the radius moves the border: 4 m covers x <= 12, 60% */
    o.uncovered_radius = 4.0;
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECKM(near_eq(r.roof_uncovered_fraction, 0.4, 0.01), "fraction %.6f at 4 m", r.roof_uncovered_fraction);
    /* no points at all: all of it */
    c.count = 0;
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(near_eq(r.roof_uncovered_fraction, 1.0, 0.0));
}

static void test_roof_uncovered_half(void)
{
    roof_half(0, 0, 0.0);
    roof_half(1, 0, 0.0);
    roof_half(0, 1, 0.1);
    roof_half(1, 1, 0.3);
}

/* A roof smaller than a lattice cell still counts with its whole area (tested at its centre). */
static void test_roof_tiny_face(void)
{
    double xyz[3] = {100.0, 100.0, 0.0};
    psimp_index v[3], g;
    psimp_mesh m;
    psimp_pointcloud c;
    psimp_eval_report r;
    mb_reset(&g_mb);
    g = mb_group(&g_mb, "building_0_roof", PSIMP_SURFACE_ROOF, 0, 0);
    v[0] = mb_v(&g_mb, 0.01, 0.01, 3); v[1] = mb_v(&g_mb, 0.11, 0.01, 3); v[2] = mb_v(&g_mb, 0.01, 0.11, 3);
    mb_face(&g_mb, g, 3, v);
    v[0] = mb_v(&g_mb, 100.01, 100.01, 3); v[1] = mb_v(&g_mb, 100.11, 100.01, 3); v[2] = mb_v(&g_mb, 100.01, 100.11, 3);
    mb_face(&g_mb, g, 3, v);
    m = mb_mesh(&g_mb);
    c = make_cloud(1, xyz, NULL);
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_OK);
    CHECK(near_eq(r.roof_area, 0.01, 1e-12));
    CHECK(near_eq(r.roof_uncovered_fraction, 0.5, 1e-12)); /* the far one */
}

/* ---- buildings and solids ---- */

static void test_solids(void)
{
    double xyz[3] = {0, 0, 0};
    psimp_mesh m;
    psimp_pointcloud c = make_cloud(1, xyz, NULL);
    psimp_eval_options o = psimp_eval_options_default();
    psimp_eval_report r;
    o.whole_mesh_check = 1;
    /* closed */
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 4, 3, 0, 0, 0, 0);
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(r.buildings == 1 && r.valid_solids == 1 && r.check.valid == 1 && r.check.closed_shells == 1);
    /* open: no roof */
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 4, 3, 0, 1, 0, 0);
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(r.buildings == 1 && r.valid_solids == 0 && r.check.valid == 0 && r.check.boundary_edges == 4);
    CHECK(r.roof_faces == 0 && r.wall_faces == 4 && r.ground_faces == 1);
    /* inside out: closed but of negative volume */
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 4, 3, 0, 0, 1, 0);
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(r.buildings == 1 && r.valid_solids == 0 && r.check.inverted_shells == 1);
    /* three buildings (ids 7, 2, 9), the middle one open; named-only groups, as OBJ gives them */
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 4, 3, 7, 0, 0, 1);
    mb_box(&g_mb, 10, 0, 4, 3, 2, 1, 0, 1);
    mb_box(&g_mb, 20, 0, 4, 6, 9, 0, 0, 1);
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(r.buildings == 3 && r.valid_solids == 2 && r.groups_from_names == 9);
    CHECK(r.faces == 17 && r.roof_faces == 2 && r.wall_faces == 12 && r.ground_faces == 3);
    CHECK(near_eq(r.faces_per_building, 17.0 / 3.0, 1e-15));
    CHECK(r.check.shells == 3 && r.check.closed_shells == 2);
    /* a roof corner lifted 5 cm: the roof is no longer planar (the walls stay so) */
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 4, 3, 0, 0, 0, 0);
    g_mb.pos[3 * 6 + 2] += 0.05;
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(r.buildings == 1 && r.valid_solids == 0 && r.check.nonplanar_faces == 1);
    o.planarity_tolerance = 0.1; /* ...unless the tolerance allows it */
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(r.valid_solids == 1);
}

/* Faces of no group and the "ground" group count as no building. */
static void test_no_building_faces(void)
{
    double xyz[3] = {0.5, 0.5, 2.0};
    psimp_index v[4], g;
    psimp_mesh m;
    psimp_pointcloud c = make_cloud(1, xyz, NULL);
    psimp_eval_report r;
    mb_reset(&g_mb);
    g = mb_group(&g_mb, "ground", PSIMP_SURFACE_GROUND, PSIMP_NONE, 1);
    v[0] = mb_v(&g_mb, 0, 0, 0); v[1] = mb_v(&g_mb, 1, 0, 0); v[2] = mb_v(&g_mb, 1, 1, 0); v[3] = mb_v(&g_mb, 0, 1, 0);
    mb_face(&g_mb, g, 4, v);
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_OK);
    CHECK(r.buildings == 0 && r.valid_solids == 0 && r.ground_faces == 1 && r.groups_from_names == 1);
    CHECK(near_eq(r.all.rms, 2.0, 1e-15) && r.faces_per_building == 0.0);
    m.face_group = NULL; m.groups = NULL; m.group_count = 0;
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_OK);
    CHECK(r.buildings == 0 && r.other_faces == 1 && r.ground_faces == 0);
}

static void test_group_names(void)
{
    int kind;
    psimp_index b;
    CHECK(psimp_eval_group_parse("ground", &kind, &b) && kind == PSIMP_SURFACE_GROUND && b == PSIMP_NONE);
    CHECK(psimp_eval_group_parse("building_12_roof", &kind, &b) && kind == PSIMP_SURFACE_ROOF && b == 12);
    CHECK(psimp_eval_group_parse("building_0_wall", &kind, &b) && kind == PSIMP_SURFACE_WALL && b == 0);
    CHECK(psimp_eval_group_parse("building_4000000000_ground", &kind, &b) && kind == PSIMP_SURFACE_GROUND &&
          b == 4000000000u);
    CHECK(!psimp_eval_group_parse("building_4294967295_roof", &kind, &b)); /* PSIMP_NONE is no id */
    CHECK(!psimp_eval_group_parse("building_x_roof", &kind, &b) && kind == PSIMP_SURFACE_NONE && b == PSIMP_NONE);
    CHECK(!psimp_eval_group_parse("building_3_", &kind, &b));
    CHECK(!psimp_eval_group_parse("building_3_roofs", &kind, &b));
    CHECK(!psimp_eval_group_parse("building__roof", &kind, &b));
    CHECK(!psimp_eval_group_parse("roof", &kind, &b));
    CHECK(!psimp_eval_group_parse("default", &kind, &b));
    CHECK(!psimp_eval_group_parse(NULL, &kind, &b));
}

/* Scratch files go to build/ when run from the repository root, else to /tmp. */
static const char *tmp_path(const char *name)
{
    static char buf[256];
    FILE *f;
    snprintf(buf, sizeof buf, "build/test_eval_%s", name);
    f = fopen(buf, "wb");
    if (f) { fclose(f); return buf; }
    snprintf(buf, sizeof buf, "/tmp/test_eval_%s", name);
    return buf;
}

/* The figures of a mesh survive OBJ (which keeps group names only). */
static void test_obj_round_trip(void)
{
    double xyz[9] = {1, 1, 3.5, 11, 1, 1, 21, 3, 7};
    uint8_t cls[3] = {6, 6, 2};
    psimp_mesh m, back;
    psimp_pointcloud c = make_cloud(3, xyz, cls);
    psimp_eval_report r0, r1;
    const char *path = tmp_path("boxes.obj");
    size_t f;
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 4, 3, 0, 0, 0, 0);
    mb_box(&g_mb, 10, 0, 4, 3, 1, 1, 0, 0);
    mb_box(&g_mb, 20, 0, 4, 6, 5, 0, 0, 0);
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r0) == PSIMP_OK);
    memset(&back, 0, sizeof back);
    CHECK(psimp_mesh_save(path, &m, 0, NULL) == PSIMP_OK);
    CHECK(psimp_mesh_load(path, NULL, &back, NULL) == PSIMP_OK);
    remove(path);
    CHECK(back.face_count == m.face_count && back.face_group != NULL);
    for (f = 0; f < back.face_count && f < m.face_count && back.face_group; ++f) /* unused groups are not written */
        CHECK(!strcmp(back.groups[back.face_group[f]].name, m.groups[m.face_group[f]].name));
    CHECK(psimp_eval_mesh(&c, &back, NULL, &r1) == PSIMP_OK);
    CHECK(r1.buildings == 3 && r1.valid_solids == 2);
    CHECK(r1.buildings == r0.buildings && r1.valid_solids == r0.valid_solids);
    CHECK(r1.roof_faces == r0.roof_faces && r1.wall_faces == r0.wall_faces && r1.ground_faces == r0.ground_faces);
    CHECK(r1.building.rms == r0.building.rms && r1.ground.rms == r0.ground.rms);
    CHECK(r1.roof_area == r0.roof_area && r1.roof_uncovered_fraction == r0.roof_uncovered_fraction);
    psimp_mesh_free(&back);
}

static void test_class_sets(void)
{
    double xyz[12] = {0.5, 0.5, 1.5, 0.5, 0.5, 2.0, 0.5, 0.5, 3.0, 0.5, 0.5, -0.25};
    uint8_t cls[4] = {6, 1, 1, 2};
    psimp_mesh m;
    psimp_pointcloud c = make_cloud(4, xyz, cls);
    psimp_eval_options o = psimp_eval_options_default();
    psimp_eval_report r;
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 1, 1, 0, 0, 0, 0);
    m = mb_mesh(&g_mb);
    psimp_eval_class_add(o.building_classes, 1);
    psimp_eval_class_add(o.building_classes, 6);
    psimp_eval_class_add(o.ground_classes, 200);
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(r.building.count == 3 && r.ground.count == 0 && r.all.count == 4);
    CHECK(near_eq(r.building.rms, sqrt((0.25 + 1.0 + 4.0) / 3.0), 1e-12));
    CHECK(near_eq(r.all.rms, sqrt((0.25 + 1.0 + 4.0 + 0.0625) / 4.0), 1e-12));
    o.within = 0.3;
    CHECK(psimp_eval_mesh(&c, &m, &o, &r) == PSIMP_OK);
    CHECK(near_eq(r.all.within_fraction, 0.25, 0.0)); /* 0.25 m only; 0.5 is past it */
    c.classification = NULL;
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_OK);
    CHECK(r.classified == 0 && r.building.count == 0 && r.ground.count == 0 && r.all.count == 4);
}

static void test_bad_input(void)
{
    double xyz[3] = {0, 0, 0};
    psimp_mesh m;
    psimp_pointcloud c = make_cloud(1, xyz, NULL);
    psimp_eval_report r;
    psimp_eval_index ix;
    mb_reset(&g_mb);
    mb_box(&g_mb, 0, 0, 1, 1, 0, 0, 0, 0);
    m = mb_mesh(&g_mb);
    CHECK(psimp_eval_mesh(NULL, &m, NULL, &r) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_eval_mesh(&c, NULL, NULL, &r) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_eval_mesh(&c, &m, NULL, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    c.xyz = NULL;
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_ERR_INVALID_ARGUMENT && r.faces == 0);
    c.xyz = xyz;
    g_mb.idx[5] = 99; /* past the vertices */
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_ERR_INVALID_ARGUMENT && r.all.count == 0);
    CHECK(psimp_eval_index_build(&m, &ix) == PSIMP_ERR_INVALID_ARGUMENT && ix.faces == NULL);
    g_mb.idx[5] = 1;
    g_mb.fg[2] = 50; /* past the groups */
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_ERR_INVALID_ARGUMENT);
    g_mb.fg[2] = 1;
    /* no faces: distances are infinite, nothing else fails */
    m.face_count = 0;
    CHECK(psimp_eval_mesh(&c, &m, NULL, &r) == PSIMP_OK);
    CHECK(r.all.count == 1 && r.all.rms == HUGE_VAL && r.faces == 0 && r.buildings == 0);
}

int main(void)
{
    RUN(test_cube_distances);
    RUN(test_nonconvex_and_tilted);
    RUN(test_index_matches_reference);
    RUN(test_roof_uncovered_half);
    RUN(test_roof_tiny_face);
    RUN(test_solids);
    RUN(test_no_building_faces);
    RUN(test_group_names);
    RUN(test_obj_round_trip);
    RUN(test_class_sets);
    RUN(test_bad_input);
    return TEST_END();
}
