/* tests/test_terrain.c - the terrain model and the ground filter (>>terrain) on generated
 * ground: planes and undulating slopes with holes, boxes for buildings, trees, low outliers. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "terrain_scene.h"

static double plane_z(double x, double y) { return 5.0 + 0.1 * x - 0.04 * y; }

/* Random ground points on a tilted plane over 60 x 40 m with a 12 x 12 m hole (no points), plus
 * non-ground points high above inside the hole (they mark the data area, not the heights). */
static size_t plane_points(double *xyz, uint8_t *gr, size_t cap)
{
    size_t n = 0;
    test_seed(7);
    while (n < cap) {
        double x = test_range(0.0, 60.0), y = test_range(0.0, 40.0);
        int hole = x > 20.0 && x < 32.0 && y > 14.0 && y < 26.0;
        if (hole && n % 3 != 0) continue;
        xyz[3 * n] = x; xyz[3 * n + 1] = y;
        xyz[3 * n + 2] = hole ? plane_z(x, y) + 8.0 : plane_z(x, y);
        gr[n] = !hole;
        n++;
    }
    return n;
}

static void test_plane_with_hole(void)
{
    enum { N = 12000 };
    static double xyz[3 * N];
    static uint8_t gr[N];
    psimp_terrain t;
    size_t n = plane_points(xyz, gr, N), i, j, holes = 0;
    double worst = 0.0, x, y;
    CHECK(psimp_terrain_build(xyz, n, gr, 0.0, NULL, &t) == PSIMP_OK);
    /* 5 points per m^2: the derived cell is the 1 m floor */
    CHECKM(fabs(t.cell - 1.0) < 1e-12, "cell %g", t.cell);
    CHECK(t.nx == 61 && t.ny == 41);
    CHECKM(t.rms < 0.03, "rms %g", t.rms);
    for (j = 0; j < t.ny; ++j)
        for (i = 0; i < t.nx; ++i) {
            double e = t.z[j * t.nx + i] - plane_z(t.x0 + (double)i * t.cell, t.y0 + (double)j * t.cell);
            if (!t.support[j * t.nx + i]) holes++;
            if (fabs(e) > worst) worst = fabs(e);
            CHECK(t.covered[j * t.nx + i] == 1); /* the hole has non-ground points */
        }
    CHECKM(holes >= 100 && holes <= 170, "%lu filled nodes", (unsigned long)holes);
    /* the fill of a plane stays on the plane within a few cm across a 12 m hole */
    CHECKM(worst < 0.15, "worst node error %g", worst);
    x = 26.0; y = 20.0;
    CHECKM(fabs(psimp_terrain_height(&t, x, y) - plane_z(x, y)) < 0.15, "centre of the hole %g", psimp_terrain_height(&t, x, y) - plane_z(x, y));
    /* bilinear between nodes, clamped outside the grid */
    x = 10.3; y = 7.7;
    CHECK(fabs(psimp_terrain_height(&t, x, y) - plane_z(x, y)) < 0.05);
    CHECK(fabs(psimp_terrain_height(&t, -50.0, 7.0) - psimp_terrain_height(&t, t.x0, 7.0)) < 1e-12);
    CHECK(fabs(psimp_terrain_height(&t, 500.0, 500.0) - t.z[t.nx * t.ny - 1]) < 1e-12);
    CHECK(psimp_terrain_covered(&t, 30.0, 20.0) == 1);
    psimp_terrain_free(&t);
    psimp_terrain_free(&t);
    CHECK(t.z == NULL && t.nx == 0);
}

/* Two clusters 30 m apart: the data area is about 2 m around each, not the gap. */
static void test_covered_and_mesh(void)
{
    enum { N = 2000 };
    static double xyz[3 * N];
    psimp_terrain t;
    psimp_mesh m;
    size_t i, f, covered = 0;
    test_seed(11);
    for (i = 0; i < N; ++i) {
        double ox = i < N / 2 ? 0.0 : 40.0;
        xyz[3 * i] = ox + test_range(0.0, 10.0);
        xyz[3 * i + 1] = test_range(0.0, 10.0);
        xyz[3 * i + 2] = 1.0 + 0.2 * xyz[3 * i];
    }
    CHECK(psimp_terrain_build(xyz, N, NULL, 1.0, NULL, &t) == PSIMP_OK);
    CHECK(psimp_terrain_covered(&t, 5.0, 5.0) == 1);
    CHECK(psimp_terrain_covered(&t, 11.0, 5.0) == 1);
    CHECK(psimp_terrain_covered(&t, 25.0, 5.0) == 0);
    CHECK(psimp_terrain_covered(&t, 38.5, 5.0) == 1);
    for (i = 0; i < t.nx * t.ny; ++i) covered += t.covered[i];
    /* two 11 x 11 node blocks at the ends of the grid, grown by 2 nodes towards each other */
    CHECKM(covered >= 2 * 12 * 11 && covered <= 2 * 13 * 11, "%lu covered", (unsigned long)covered);
    CHECK(psimp_terrain_mesh(&t, NULL, NULL, NULL, &m) == PSIMP_OK);
    CHECK(m.group_count == 1 && m.groups[0].kind == PSIMP_SURFACE_GROUND && m.groups[0].building == PSIMP_NONE);
    CHECK(strcmp(m.groups[0].name, "ground") == 0);
    CHECK(m.face_count > 0 && m.face_count % 2 == 0);
    for (f = 0; f < m.face_count; ++f) {
        const psimp_index *v = m.face_indices + m.face_offsets[f];
        const double *a = m.positions + 3 * v[0], *b = m.positions + 3 * v[1], *c = m.positions + 3 * v[2];
        double cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        CHECK(m.face_offsets[f + 1] - m.face_offsets[f] == 3);
        CHECK(m.face_group[f] == 0);
        CHECKM(cross > 0.0, "face %lu not counter-clockwise", (unsigned long)f);
        CHECK(psimp_terrain_covered(&t, (a[0] + b[0] + c[0]) / 3.0, (a[1] + b[1] + c[1]) / 3.0));
        CHECK(fabs(a[2] - (1.0 + 0.2 * a[0])) < 0.2);
    }
    psimp_mesh_free(&m);
    psimp_terrain_free(&t);
}

static int keep_left(void *user, const psimp_terrain *t, size_t i, size_t j)
{
    (void)t; (void)j;
    return i < *(const size_t *)user;
}

static void test_mesh_keep(void)
{
    double xyz[12] = {0, 0, 1, 4, 0, 2, 0, 3, 3, 4, 3, 4};
    psimp_terrain t;
    psimp_mesh m;
    size_t lim = 2;
    CHECK(psimp_terrain_build(xyz, 4, NULL, 1.0, NULL, &t) == PSIMP_OK);
    CHECK(t.nx == 5 && t.ny == 4);
    CHECK(psimp_terrain_mesh(&t, keep_left, &lim, NULL, &m) == PSIMP_OK);
    CHECK(m.face_count == 2 * 2 * 3);
    CHECK(m.vertex_count == 3 * 4);
    psimp_mesh_free(&m);
    lim = 0;
    CHECK(psimp_terrain_mesh(&t, keep_left, &lim, NULL, &m) == PSIMP_OK);
    CHECK(m.face_count == 0 && m.vertex_count == 0 && m.group_count == 1);
    psimp_mesh_free(&m);
    psimp_terrain_free(&t);
}

/* The selection the terrain's medians use (psimp__cloud_nth): the value of rank k, with every value
 * after it at least that (the median of an even count reads the upper part). */
static void test_select(void)
{
    double a[64], b[64];
    int rep;
    test_seed(3);
    for (rep = 0; rep < 200; ++rep) {
        size_t n = 1 + (size_t)(test_uniform() * 40.0), k, i, below = 0, equal = 0;
        double v;
        for (i = 0; i < n; ++i) a[i] = b[i] = (double)(int)(test_uniform() * 6.0);
        k = (size_t)(test_uniform() * (double)n);
        v = psimp__cloud_nth(a, n, k);
        for (i = 0; i < n; ++i) { below += b[i] < v; equal += b[i] == v; }
        CHECKM(below <= k && k < below + equal, "n %lu k %lu", (unsigned long)n, (unsigned long)k);
        for (i = k + 1; i < n; ++i) CHECK(a[i] >= v); /* the median of an even count reads the upper part */
    }
}

/* The fill stays near a plane across a big hole (80 x 70 nodes, 10 m of rise) and around sparse
 * known nodes; the small gaps come within 10 cm of it, the known nodes keep their values. */
/* The fill of a plane with holes, for grids starting at even and odd world indices (the
 * pyramid's coarse nodes then sit one node before the grid's first). */
static void test_fill_plane(void)
{
    enum { NX = 120, NY = 90 };
    static double z[NX * NY];
    static unsigned char known[NX * NY];
    static const double off[3][2] = {{0.0, 0.0}, {-7.0, 3.0}, {1.0, -1.0}};
    size_t i, j, m, o;
    double worst, worst_small, ss;
    psimp__tgrid g;
    memset(&g, 0, sizeof g);
    g.nx = NX; g.ny = NY; g.cell = 1.0;
    for (o = 0; o < 3; ++o) {
        g.ox = off[o][0]; g.oy = off[o][1];
        worst = worst_small = ss = 0.0; m = 0;
        test_seed(8);
        for (j = 0; j < NY; ++j)
            for (i = 0; i < NX; ++i) {
                int hole = (i > 20 && i < 100 && j > 10 && j < 80) || test_uniform() < 0.3;
                known[j * NX + i] = !hole;
                z[j * NX + i] = hole ? 1e3 : 2.0 + 0.1 * (double)i - 0.04 * (double)j;
            }
        CHECK(psimp__terrain_fill(NULL, z, known, &g) == PSIMP_OK);
        for (j = 0; j < NY; ++j)
            for (i = 0; i < NX; ++i) {
                double e = fabs(z[j * NX + i] - (2.0 + 0.1 * (double)i - 0.04 * (double)j));
                int big = i > 20 && i < 100 && j > 10 && j < 80;
                if (known[j * NX + i]) { CHECK(e == 0.0); continue; }
                if (e > worst) worst = e;
                if (!big && e > worst_small) worst_small = e;
                ss += e * e; m++;
            }
        printf("  fill (grid from world %g, %g): worst %.3f, rms %.3f, outside the big hole %.3f\n", g.ox, g.oy, worst,
               sqrt(ss / (double)m), worst_small);
        CHECKM(worst < 0.6 && sqrt(ss / (double)m) < 0.2, "worst %g, rms %g", worst, sqrt(ss / (double)m));
        CHECKM(worst_small < 0.1, "worst outside the big hole %g", worst_small);
    }
    memset(known, 0, sizeof known);
    CHECK(psimp__terrain_fill(NULL, z, known, &g) == PSIMP_ERR_DEGENERATE);
    /* a single known node on grids of 1 and 2 nodes a side, from odd world indices */
    g.nx = 2; g.ny = 2; g.ox = -1.0; g.oy = -1.0;
    z[0] = 4.0; known[0] = 1;
    CHECK(psimp__terrain_fill(NULL, z, known, &g) == PSIMP_OK);
    CHECK(z[1] == 4.0 && z[2] == 4.0 && z[3] == 4.0);
    g.nx = 2; g.ny = 1; g.ox = 3.0; g.oy = 5.0;
    CHECK(psimp__terrain_fill(NULL, z, known, &g) == PSIMP_OK);
    CHECK(z[1] == 4.0);
}

/* the van Herk / Gil-Werman sliding min and max against the plain definition */
static void test_slide(void)
{
    double a[50], g[50], h[50], out[50];
    int rep;
    test_seed(4);
    for (rep = 0; rep < 400; ++rep) {
        size_t n = 1 + (size_t)(test_uniform() * 49.0), r = (size_t)(test_uniform() * 30.0), i, k;
        int mx = rep & 1;
        for (i = 0; i < n; ++i) a[i] = (double)(int)(test_uniform() * 100.0);
        psimp__ground_slide(a, n, r, mx, g, h, out);
        for (i = 0; i < n; ++i) {
            double best = a[i];
            for (k = i >= r ? i - r : 0; k <= i + r && k < n; ++k) best = mx ? (a[k] > best ? a[k] : best) : (a[k] < best ? a[k] : best);
            CHECKM(out[i] == best, "n %lu r %lu i %lu", (unsigned long)n, (unsigned long)r, (unsigned long)i);
        }
    }
}

static void test_terrain_errors(void)
{
    double xyz[6] = {0, 0, 0, 1, 1, 1};
    uint8_t none[2] = {0, 0};
    psimp_terrain t;
    psimp_mesh m;
    psimp_result r;
    CHECK(psimp_terrain_build(NULL, 2, NULL, 0.0, NULL, &t) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_terrain_build(xyz, 0, NULL, 0.0, NULL, &t) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_terrain_build(xyz, 2, NULL, -1.0, NULL, &t) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_terrain_build(xyz, 2, none, 0.0, NULL, &t) == PSIMP_ERR_DEGENERATE);
    CHECK(t.z == NULL && t.nx == 0);
    xyz[4] = HUGE_VAL;
    CHECK(psimp_terrain_build(xyz, 2, NULL, 0.0, NULL, &t) == PSIMP_ERR_NONFINITE);
    xyz[4] = 1e12;
    CHECK(psimp_terrain_build(xyz, 2, NULL, 0.01, NULL, &t) == PSIMP_ERR_TOO_LARGE);
    /* a derived cell grows until the grid fits */
    CHECK(psimp_terrain_build(xyz, 2, NULL, 0.0, NULL, &t) == PSIMP_OK && t.nx * t.ny <= ((size_t)1 << 27));
    psimp_terrain_free(&t);
    xyz[4] = 1.0;
    memset(&t, 0, sizeof t);
    CHECK(psimp_terrain_mesh(&t, NULL, NULL, NULL, &m) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(m.face_count == 0 && m.positions == NULL);
    CHECK(psimp_terrain_height(&t, 1.0, 1.0) == 0.0 && psimp_terrain_covered(&t, 1.0, 1.0) == 0);
    /* a single point: a one-node grid */
    CHECK(psimp_terrain_build(xyz, 1, NULL, 0.0, NULL, &t) == PSIMP_OK);
    CHECK(t.nx == 1 && t.ny == 1 && t.z[0] == 0.0 && t.rms == 0.0);
    CHECK(psimp_terrain_mesh(&t, NULL, NULL, NULL, &m) == PSIMP_OK && m.face_count == 0);
    psimp_mesh_free(&m);
    psimp_terrain_free(&t);
    {
        enum { N = 3000 };
        static double p[3 * N];
        static uint8_t g[N];
        size_t n = plane_points(p, g, N);
        FAULT_INJECT(r, { r = psimp_terrain_build(p, n, g, 0.0, NULL, &t);
                          if (r == PSIMP_OK) { r = psimp_terrain_mesh(&t, NULL, NULL, NULL, &m); psimp_mesh_free(&m); }
                          psimp_terrain_free(&t); });
    }
}

/* ---- the ground filter ---- */

static void scene_score(const terrain_scene *s, const uint8_t *cls, double *acc, double *ground_ok, double *other_ok)
{
    size_t i, ok = 0, ng = 0, gok = 0, oo = 0;
    for (i = 0; i < s->count; ++i) {
        ok += cls[i] == s->truth[i];
        if (s->truth[i] == 2) { ng++; gok += cls[i] == 2; } else oo += cls[i] == 1;
    }
    *acc = (double)ok / (double)s->count;
    *ground_ok = (double)gok / (double)ng;
    *other_ok = (double)oo / (double)(s->count - ng);
}

static void test_filter_scene(void)
{
    terrain_scene s;
    psimp_pointcloud cloud;
    uint8_t *cls, *cls2;
    psimp_terrain t;
    double acc, gok, ook, ss = 0.0;
    size_t i, low_ok = 0, low = 0;
    CHECK(terrain_scene_make(&s, 200.0, 3.0, 5));
    memset(&cloud, 0, sizeof cloud);
    cloud.count = s.count; cloud.xyz = s.xyz;
    cls = (uint8_t *)malloc(s.count);
    cls2 = (uint8_t *)malloc(s.count);
    CHECK(psimp_ground_filter(&cloud, NULL, cls) == PSIMP_OK);
    scene_score(&s, cls, &acc, &gok, &ook);
    printf("  scene: %lu points, %.2f%% right, ground kept %.2f%%, the rest rejected %.2f%%\n",
           (unsigned long)s.count, 100.0 * acc, 100.0 * gok, 100.0 * ook);
    CHECKM(acc >= 0.97, "accuracy %.4f", acc);
    CHECKM(gok >= 0.97 && ook >= 0.95, "ground %.4f, other %.4f", gok, ook);
    for (i = 0; i < s.count; ++i)
        if (s.xyz[3 * i + 2] < terrain_scene_ground(s.xyz[3 * i], s.xyz[3 * i + 1]) - 1.0) { low++; low_ok += cls[i] == 1; }
    CHECKM(low > 0 && low_ok == low, "%lu of %lu low outliers rejected", (unsigned long)low_ok, (unsigned long)low);
    CHECK(psimp_ground_filter(&cloud, NULL, cls2) == PSIMP_OK);
    CHECK(memcmp(cls, cls2, s.count) == 0);
    /* the terrain model from the filter's ground follows the true ground */
    for (i = 0; i < s.count; ++i) cls2[i] = cls[i] == 2;
    CHECK(psimp_terrain_build(s.xyz, s.count, cls2, 0.0, NULL, &t) == PSIMP_OK);
    for (i = 0; i < t.nx * t.ny; ++i) {
        double e = t.z[i] - terrain_scene_ground(t.x0 + (double)(i % t.nx) * t.cell, t.y0 + (double)(i / t.nx) * t.cell);
        ss += e * e;
    }
    ss = sqrt(ss / (double)(t.nx * t.ny));
    printf("  terrain: %lu x %lu nodes of %.2f m, RMS to the true ground %.3f m, to its points %.3f m\n",
           (unsigned long)t.nx, (unsigned long)t.ny, t.cell, ss, t.rms);
    CHECKM(ss < 0.15, "terrain RMS to the true ground %g", ss);
    CHECKM(t.rms < 0.05, "terrain RMS to its points %g", t.rms);
    psimp_terrain_free(&t);
    free(cls); free(cls2);
    terrain_scene_free(&s);
}

/* A cloud cut differently (a tile and its overlap) labels a point and fills a node as the whole
 * cloud does, away from the cut: the grids sit at world multiples of the cell and every level of
 * the fill halves world indices. Crops in x of the 200 m scene; the comparison band lies more
 * than 45 m inside every crop (twice the largest window, and the fill's reach). The terrain cell
 * is given: a derived one follows each crop's own spacing. */
static void test_crop_invariance(void)
{
    static const double cut[3][2] = {{-1.0, 201.0}, {0.3, 171.7}, {29.45, 200.5}};
    terrain_scene s;
    psimp_pointcloud cloud, crop;
    uint8_t *cls[3], *gr;
    psimp_terrain t[3];
    size_t *map, i, k, c, same = 0, band = 0, nodes = 0, diff = 0;
    CHECK(terrain_scene_make(&s, 200.0, 3.0, 11));
    memset(&cloud, 0, sizeof cloud);
    cloud.count = s.count; cloud.xyz = s.xyz;
    map = (size_t *)malloc(s.count * sizeof(size_t));
    gr = (uint8_t *)malloc(s.count);
    crop = cloud;
    crop.xyz = (double *)malloc(3 * s.count * sizeof(double));
    for (c = 0; c < 3; ++c) {
        cls[c] = (uint8_t *)calloc(s.count, 1);
        for (i = 0, k = 0; i < s.count; ++i)
            if (s.xyz[3 * i] >= cut[c][0] && s.xyz[3 * i] < cut[c][1]) {
                memcpy(crop.xyz + 3 * k, s.xyz + 3 * i, 3 * sizeof(double));
                map[k++] = i;
            }
        crop.count = k;
        CHECK(psimp_ground_filter(&crop, NULL, gr) == PSIMP_OK);
        for (i = 0; i < k; ++i) cls[c][map[i]] = gr[i];
        for (i = 0; i < k; ++i) gr[i] = gr[i] == 2;
        CHECK(psimp_terrain_build(crop.xyz, k, gr, 1.0, NULL, &t[c]) == PSIMP_OK);
    }
    for (i = 0; i < s.count; ++i) {
        double x = s.xyz[3 * i];
        if (x < 75.0 || x > 125.0) continue;
        band++;
        same += cls[0][i] == cls[1][i] && cls[0][i] == cls[2][i];
    }
    CHECKM(band > 10000 && same == band, "%lu of %lu labels as in the whole cloud", (unsigned long)same, (unsigned long)band);
    for (i = 0; i < t[0].nx * t[0].ny; ++i) {
        double x = t[0].x0 + (double)(i % t[0].nx) * t[0].cell, y = t[0].y0 + (double)(i / t[0].nx) * t[0].cell;
        double z0 = t[0].z[i], z1 = psimp_terrain_height(&t[1], x, y), z2 = psimp_terrain_height(&t[2], x, y);
        if (x < 75.0 || x > 125.0) continue;
        nodes++;
        diff += fabs(z1 - z0) > 1e-9 * (1.0 + fabs(z0)) || fabs(z2 - z0) > 1e-9 * (1.0 + fabs(z0));
    }
    CHECKM(nodes > 1000 && diff == 0, "%lu of %lu nodes differ from the whole cloud's", (unsigned long)diff, (unsigned long)nodes);
    { /* the job's spacing over two files, as `polysimp tile` measures it: that of the whole */
        psimp_pointcloud part[2];
        double whole, split;
        memset(part, 0, sizeof part);
        part[0].xyz = s.xyz; part[0].count = s.count / 2;
        part[1].xyz = s.xyz + 3 * (s.count / 2); part[1].count = s.count - s.count / 2;
        CHECK(psimp_point_spacing(&cloud, 1, NULL, &whole) == PSIMP_OK);
        CHECK(psimp_point_spacing(part, 2, NULL, &split) == PSIMP_OK);
        CHECKM(whole == split && whole > 0.4 && whole < 0.8, "spacing %g whole, %g in two parts", whole, split);
        CHECK(psimp_point_spacing(NULL, 1, NULL, &whole) == PSIMP_ERR_INVALID_ARGUMENT);
        CHECK(psimp_point_spacing(part, 0, NULL, &whole) == PSIMP_OK && whole == 1.0);
    }
    for (c = 0; c < 3; ++c) { psimp_terrain_free(&t[c]); free(cls[c]); }
    free(crop.xyz); free(map); free(gr);
    terrain_scene_free(&s);
}

static int cancel_at_half(void *user, const char *stage, double f)
{
    (void)user;
    return strcmp(stage, "ground") == 0 && f > 0.5;
}

static void test_filter_errors(void)
{
    terrain_scene s;
    psimp_pointcloud cloud;
    psimp_ground_options o = psimp_ground_options_default();
    uint8_t *cls;
    psimp_result r;
    CHECK(terrain_scene_make(&s, 60.0, 2.0, 9));
    memset(&cloud, 0, sizeof cloud);
    cloud.count = s.count; cloud.xyz = s.xyz;
    cls = (uint8_t *)malloc(s.count);
    CHECK(psimp_ground_filter(NULL, &o, cls) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_ground_filter(&cloud, &o, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    o.slope = -1.0;
    CHECK(psimp_ground_filter(&cloud, &o, cls) == PSIMP_ERR_INVALID_ARGUMENT);
    o.slope = 0.0; o.cell = 0.001;
    s.xyz[0] = 1e7;
    CHECK(psimp_ground_filter(&cloud, &o, cls) == PSIMP_ERR_TOO_LARGE);
    o.cell = 0.0; /* derived: grows until the grid fits */
    CHECK(psimp_ground_filter(&cloud, &o, cls) == PSIMP_OK);
    s.xyz[0] = NAN;
    CHECK(psimp_ground_filter(&cloud, NULL, cls) == PSIMP_ERR_NONFINITE);
    s.xyz[0] = 1.0;
    o.cell = 0.0;
    o.progress = cancel_at_half;
    CHECK(psimp_ground_filter(&cloud, &o, cls) == PSIMP_ERR_CANCELLED);
    o.progress = NULL;
    cloud.count = 0;
    CHECK(psimp_ground_filter(&cloud, &o, cls) == PSIMP_OK);
    cloud.count = 1;
    CHECK(psimp_ground_filter(&cloud, &o, cls) == PSIMP_OK && cls[0] == 2);
    cloud.count = s.count;
    FAULT_INJECT(r, { r = psimp_ground_filter(&cloud, &o, cls); });
    free(cls);
    terrain_scene_free(&s);
}

/* The scene's ground mesh (psimp__scene_tin_mesh) over a 300 x 150 node grid (several RTIN
 * blocks): hills, a kerb, a pond without data and two buildings. No crack (no vertex inside
 * another face's edge), every face counter-clockwise seen from above, every vertex a terrain
 * node, the data area outside the buildings covered, nothing over a building's inside, the
 * terrain close to the mesh, and far fewer faces than the grid. */
static int tin_inside(const double *a, const double *b, const double *c, double x, double y)
{
    double d0 = (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]);
    double d1 = (c[0] - b[0]) * (y - b[1]) - (c[1] - b[1]) * (x - b[0]);
    double d2 = (a[0] - c[0]) * (y - c[1]) - (a[1] - c[1]) * (x - c[0]);
    return d0 > 0.0 && d1 > 0.0 && d2 > 0.0;
}
/* The face of `m` over (x, y), or m->face_count. */
static size_t tin_face_at(const psimp_mesh *m, double x, double y)
{
    size_t f;
    for (f = 0; f < m->face_count; ++f) {
        const psimp_index *v = m->face_indices + m->face_offsets[f];
        if (tin_inside(m->positions + 3 * (size_t)v[0], m->positions + 3 * (size_t)v[1], m->positions + 3 * (size_t)v[2], x, y))
            break;
    }
    return f;
}
static void test_ground_tin(void)
{
    enum { NX = 300, NY = 150 };
    psimp_terrain T;
    psimp_mesh m;
    unsigned char *mask = (unsigned char *)calloc(NX * NY, 1);
    psimp_index *at = (psimp_index *)malloc(NX * NY * sizeof(psimp_index));
    size_t i, j, f, off_node = 0, cracks = 0, cw = 0, over_building = 0, missed = 0;
    double worst = 0.0;
    psimp_result r = PSIMP_OK;
    memset(&T, 0, sizeof T);
    T.x0 = 1000.0; T.y0 = 2000.0; T.cell = 1.0; T.nx = NX; T.ny = NY;
    T.z = (double *)malloc(NX * NY * sizeof(double));
    T.covered = (unsigned char *)malloc(NX * NY);
    CHECK(mask && at && T.z && T.covered);
    for (j = 0; j < NY; ++j)
        for (i = 0; i < NX; ++i) {
            double x = (double)i, y = (double)j, dx = x - 90.0, dy = y - 70.0;
            T.z[j * NX + i] = 3.0 * sin(x / 40.0) * cos(y / 30.0) + (i > 180 ? 0.3 : 0.0) + 0.002 * x;
            T.covered[j * NX + i] = dx * dx + dy * dy > 15.0 * 15.0;
            mask[j * NX + i] = (i >= 20 && i <= 45 && j >= 100 && j <= 120) || (i >= 200 && i <= 203 && j >= 10 && j <= 140);
        }
    CHECK(psimp__scene_tin_mesh(&T, mask, NULL, &m) == PSIMP_OK);
    CHECK(m.face_count > 0 && m.group_count == 1 && m.groups[0].kind == PSIMP_SURFACE_GROUND);
    CHECKM(m.face_count < (NX - 1) * (NY - 1) / 2, "%zu faces over %d squares", m.face_count, (NX - 1) * (NY - 1));
    for (i = 0; i < NX * NY; ++i) at[i] = PSIMP_NONE;
    for (i = 0; i < m.vertex_count; ++i) {
        const double *p = m.positions + 3 * i;
        double fx = p[0] - T.x0, fy = p[1] - T.y0;
        size_t xi = (size_t)(fx + 0.5), yj = (size_t)(fy + 0.5);
        if (fx != (double)xi || fy != (double)yj || xi >= NX || yj >= NY || p[2] != T.z[yj * NX + xi]) off_node++;
        else at[yj * NX + xi] = (psimp_index)i;
    }
    CHECKM(off_node == 0, "%zu vertices off the terrain nodes", off_node);
    for (f = 0; f < m.face_count && off_node == 0; ++f) {
        const psimp_index *v = m.face_indices + m.face_offsets[f];
        const double *p[3];
        double nx, ny, nz;
        size_t e;
        CHECK(m.face_offsets[f + 1] - m.face_offsets[f] == 3);
        p[0] = m.positions + 3 * (size_t)v[0]; p[1] = m.positions + 3 * (size_t)v[1]; p[2] = m.positions + 3 * (size_t)v[2];
        nx = (p[1][1] - p[0][1]) * (p[2][2] - p[0][2]) - (p[1][2] - p[0][2]) * (p[2][1] - p[0][1]);
        ny = (p[1][2] - p[0][2]) * (p[2][0] - p[0][0]) - (p[1][0] - p[0][0]) * (p[2][2] - p[0][2]);
        nz = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
        if (nz <= 0.0) { cw++; continue; }
        for (e = 0; e < 3; ++e) { /* the grid nodes strictly inside an edge: none may be a vertex */
            long x0 = (long)(p[e][0] - T.x0), y0 = (long)(p[e][1] - T.y0);
            long dx = (long)(p[(e + 1) % 3][0] - T.x0) - x0, dy = (long)(p[(e + 1) % 3][1] - T.y0) - y0;
            long g = labs(dx) > labs(dy) ? labs(dx) : labs(dy), s;
            if (dx != 0 && dy != 0 && labs(dx) != labs(dy)) { cracks++; continue; } /* RTIN edges: axis or diagonal */
            for (s = 1; s < g; ++s)
                if (at[(size_t)(y0 + s * dy / g) * NX + (size_t)(x0 + s * dx / g)] != PSIMP_NONE) cracks++;
        }
        for (j = 0; j < NY; ++j) /* the terrain nodes under the face against its plane */
            for (i = 0; i < NX; ++i) {
                double x = T.x0 + (double)i + 1e-7, y = T.y0 + (double)j + 2e-7, z;
                if (!tin_inside(p[0], p[1], p[2], x, y)) continue;
                z = p[0][2] - (nx * (x - p[0][0]) + ny * (y - p[0][1])) / nz;
                if (fabs(z - T.z[j * NX + i]) > worst) worst = fabs(z - T.z[j * NX + i]);
            }
    }
    CHECKM(cw == 0, "%zu faces not counter-clockwise", cw);
    CHECKM(cracks == 0, "%zu cracks (a vertex inside an edge)", cracks);
    for (j = 0; j + 1 < NY; ++j)
        for (i = 0; i + 1 < NX; ++i) {
            size_t q = j * NX + i;
            int in_b = mask[q] && mask[q + 1] && mask[q + NX] && mask[q + NX + 1];
            int data = T.covered[q] && T.covered[q + 1] && T.covered[q + NX] && T.covered[q + NX + 1];
            double x = T.x0 + (double)i, y = T.y0 + (double)j;
            if (i % 3 != 0 && !in_b) continue; /* a sample of the squares: the search is linear */
            if (in_b) over_building += tin_face_at(&m, x + 0.3, y + 0.6) < m.face_count ||
                                       tin_face_at(&m, x + 0.6, y + 0.3) < m.face_count;
            else if (data) missed += tin_face_at(&m, x + 0.3, y + 0.6) == m.face_count ||
                                     tin_face_at(&m, x + 0.6, y + 0.3) == m.face_count;
        }
    CHECKM(over_building == 0, "%zu squares inside a building under ground", over_building);
    CHECKM(missed == 0, "%zu squares of the data area without ground", missed);
    CHECKM(worst <= 2.0 * PSIMP__SCENE_TIN_TOLERANCE, "terrain %.3f m from the ground mesh", worst);
    printf("ground tin: %zu faces, %zu vertices, terrain within %.3f m\n", m.face_count, m.vertex_count, worst);
    psimp_mesh_free(&m);
    FAULT_INJECT(r, { r = psimp__scene_tin_mesh(&T, mask, NULL, &m);
                      if (r == PSIMP_OK) psimp_mesh_free(&m);
                      else CHECK(m.face_count == 0 && m.positions == NULL); });
    free(T.z); free(T.covered); free(mask); free(at);
}

int main(void)
{
    RUN(test_plane_with_hole);
    RUN(test_covered_and_mesh);
    RUN(test_mesh_keep);
    RUN(test_ground_tin);
    RUN(test_select);
    RUN(test_slide);
    RUN(test_fill_plane);
    RUN(test_terrain_errors);
    RUN(test_filter_scene);
    RUN(test_crop_invariance);
    RUN(test_filter_errors);
    return TEST_END();
}
