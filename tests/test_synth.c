/* tests/test_synth.c - the scene generator itself (examples/psimp_synth.h): the building scenes
 * stay bit-identical, and the realistic airborne scenes (synth_city_*) keep their promises:
 * determinism, LAS written and read back (coordinates to the scale, classes, returns), the class
 * error rate, terrain slope and relief, trees with several returns, no points on water or in
 * occlusion gaps, and ground truth counts that agree with the points.
 * Scratch files go to build/ (or /tmp); nothing is read from ../shared. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"

static const char *tmp_dir = "build";
static char tmp_buf[2][256];
static const char *tmp_path(int slot, const char *name)
{
    snprintf(tmp_buf[slot], sizeof tmp_buf[slot], "%s/test_synth_%s", tmp_dir, name);
    return tmp_buf[slot];
}
static void pick_tmp_dir(void)
{
    FILE *f = fopen(tmp_path(0, "probe"), "wb");
    if (f) { fclose(f); remove(tmp_path(0, "probe")); } else tmp_dir = "/tmp";
}

static unsigned long long fnv(const void *p, size_t n, unsigned long long h)
{
    const unsigned char *c = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; ++i) { h ^= c[i]; h *= 1099511628211ULL; }
    return h;
}

/* Reads a whole file; NULL when it cannot. */
static unsigned char *slurp(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    unsigned char *d;
    long n;
    *size = 0;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    d = (unsigned char *)malloc(n > 0 ? (size_t)n : 1);
    if (d && n > 0 && fread(d, 1, (size_t)n, f) != (size_t)n) { free(d); d = NULL; }
    fclose(f);
    if (d) *size = (size_t)n;
    return d;
}
static unsigned rd16(const unsigned char *p) { return (unsigned)p[0] | ((unsigned)p[1] << 8); }
static unsigned long rd32(const unsigned char *p)
{
    return (unsigned long)p[0] | ((unsigned long)p[1] << 8) | ((unsigned long)p[2] << 16) | ((unsigned long)p[3] << 24);
}
static double rdf64(const unsigned char *p)
{
    unsigned long long u = 0;
    double d;
    int k;
    for (k = 7; k >= 0; --k) u = (u << 8) | p[k];
    memcpy(&d, &u, 8);
    return d;
}

/* The building scenes of synth_make, which the pipeline tests depend on, do not change. */
static void test_building_scenes_unchanged(void)
{
    int k;
    for (k = 0; k < 2; ++k) {
        synth_options o = synth_options_default();
        synth_scene s;
        unsigned long long h = 1469598103934665603ULL;
        if (k == 1) { o.seed = 218; o.building_count = 6; o.offset_x = 548875.0; o.offset_y = 4176972.0; o.wall_sigma = 0.2; }
        CHECK(synth_make(&o, &s) == 0);
        h = fnv(s.xyz, 3 * s.point_count * sizeof(double), h);
        h = fnv(s.truth, s.point_count * sizeof(int32_t), h);
        h = fnv(s.wall, s.point_count * sizeof(int32_t), h);
        CHECKM(s.point_count == (k ? 129030u : 85689u), "scene %d: %zu points", k, s.point_count);
        CHECKM(h == (k ? 0x9ae85935a969691cULL : 0xe7ad9f7ba04b9abeULL), "scene %d: hash %016llx", k, h);
        synth_free(&s);
    }
}

static int same_city(const synth_city *a, const synth_city *b)
{
    size_t n = a->point_count;
    return a->point_count == b->point_count && a->pulse_count == b->pulse_count &&
           !memcmp(a->xyz, b->xyz, 3 * n * sizeof(double)) && !memcmp(a->cls, b->cls, n) &&
           !memcmp(a->true_cls, b->true_cls, n) && !memcmp(a->returns, b->returns, n) &&
           !memcmp(a->surface, b->surface, n * sizeof(int32_t)) && !memcmp(a->object, b->object, n * sizeof(int32_t)) &&
           a->building_count == b->building_count && a->tree_count == b->tree_count && a->facet_count == b->facet_count;
}

/* Same seed, same scene and same LAS bytes; another seed, another scene. */
static void test_determinism(void)
{
    synth_city_options o;
    synth_city a, b, c;
    unsigned char *fa, *fb;
    size_t na, nb;
    CHECK(synth_city_scene_options(SYNTH_SCENE_TOWN, 5, &o) == 0);
    o.density = 2.0;
    CHECK(synth_city_make(&o, &a) == 0);
    CHECK(synth_city_make(&o, &b) == 0);
    o.seed = 6;
    CHECK(synth_city_make(&o, &c) == 0);
    CHECK(a.point_count > 50000);
    CHECK(same_city(&a, &b));
    CHECK(!same_city(&a, &c));
    CHECK(synth_city_save_las(&a, tmp_path(0, "a.las"), 0, 0) == 0);
    CHECK(synth_city_save_las(&b, tmp_path(1, "b.las"), 0, 0) == 0);
    fa = slurp(tmp_path(0, "a.las"), &na);
    fb = slurp(tmp_path(1, "b.las"), &nb);
    CHECK(fa && fb && na == nb && na == 227 + 28 * a.point_count && !memcmp(fa, fb, na));
    free(fa); free(fb);
    remove(tmp_path(0, "a.las")); remove(tmp_path(1, "b.las"));
    synth_city_free(&a); synth_city_free(&b); synth_city_free(&c);
    synth_city_free(&c); /* twice is allowed */
}

/* The LAS file reads back through psimp_pointcloud_load with the same coordinates to the scale
 * and the same classes; the header and the return bits are as LAS 1.2 format 1 says. */
static void test_las_roundtrip(void)
{
    synth_city_options o;
    synth_city s;
    psimp_pointcloud c;
    psimp_diag diag;
    unsigned char *d;
    size_t n, i, bad_xyz = 0, bad_cls = 0, bad_ret = 0, bad_true = 0;
    unsigned long by_ret[5] = {0, 0, 0, 0, 0};
    int use_true;
    CHECK(synth_city_scene_options(SYNTH_SCENE_HOUSE_TREE, 3, &o) == 0);
    o.offset_x = 548875.0; o.offset_y = 4176972.0; o.offset_z = 30.0;
    CHECK(synth_city_make(&o, &s) == 0);
    for (use_true = 0; use_true < 2; ++use_true) {
        const double scale = use_true ? 0.01 : 0.001;
        CHECK(synth_city_save_las(&s, tmp_path(0, "rt.las"), scale, use_true) == 0);
        memset(&diag, 0, sizeof diag);
        CHECK(psimp_pointcloud_load(tmp_path(0, "rt.las"), NULL, &c, &diag) == PSIMP_OK);
        CHECK(c.count == s.point_count && c.classification != NULL && c.normals == NULL);
        for (i = 0; i < c.count && i < s.point_count && c.classification; ++i) {
            int k;
            for (k = 0; k < 3; ++k)
                if (fabs(c.xyz[3 * i + k] - s.xyz[3 * i + k]) > 0.5 * scale + 1e-6) bad_xyz++;
            if (c.classification[i] != (use_true ? s.true_cls[i] : s.cls[i])) bad_cls++;
        }
        psimp_pointcloud_free(&c);
        d = slurp(tmp_path(0, "rt.las"), &n);
        CHECK(d && n == 227 + 28 * s.point_count);
        if (d && n == 227 + 28 * s.point_count) {
            CHECK(!memcmp(d, "LASF", 4) && d[24] == 1 && d[25] == 2 && rd16(d + 94) == 227 && rd32(d + 96) == 227);
            CHECK(d[104] == 1 && rd16(d + 105) == 28 && rd32(d + 107) == s.point_count && rd32(d + 100) == 0);
            CHECK(rdf64(d + 131) == scale && rdf64(d + 139) == scale && rdf64(d + 147) == scale);
            CHECK(rdf64(d + 179) >= rdf64(d + 187) && rdf64(d + 187) >= 548875.0 - 1.0 && rdf64(d + 203) >= 4176972.0 - 1.0);
            for (i = 0; i < s.point_count; ++i) {
                const unsigned char *p = d + 227 + 28 * i;
                int rn = p[14] & 7, nr = (p[14] >> 3) & 7;
                if (rn != (s.returns[i] & 15) || nr != (s.returns[i] >> 4) || rn < 1 || rn > nr) bad_ret++;
                if (rn >= 1 && rn <= 5 && !use_true) by_ret[rn - 1]++;
                if (use_true && p[15] != s.true_cls[i]) bad_true++;
            }
            if (!use_true) {
                int k;
                for (k = 0; k < 5; ++k) CHECKM(rd32(d + 111 + 4 * k) == by_ret[k], "by return %d", k + 1);
                CHECK(by_ret[1] > 0); /* the tree gives second returns */
            }
        }
        free(d);
        remove(tmp_path(0, "rt.las"));
    }
    CHECKM(bad_xyz == 0 && bad_cls == 0 && bad_ret == 0 && bad_true == 0, "%zu coordinates, %zu classes, %zu returns, %zu true classes differ",
           bad_xyz, bad_cls, bad_ret, bad_true);
    CHECK(synth_city_save_las(&s, "/nonexistent-dir/x.las", 0, 0) == -1);
    CHECK(synth_city_save_truth(&s, "/nonexistent-dir/x.txt") == -1);
    CHECK(synth_city_save_truth(&s, tmp_path(0, "truth.txt")) == 0);
    d = slurp(tmp_path(0, "truth.txt"), &n);
    CHECK(d && n > 12 * s.point_count);
    free(d);
    remove(tmp_path(0, "truth.txt"));
    synth_city_free(&s);
}

/* Share of the misclassified points with another point of the same wrong class within 1.5 m. */
static double clustered_share(const synth_city *s)
{
    size_t i, j, wrong = 0, near = 0, *w = (size_t *)malloc((s->point_count + 1) * sizeof(size_t));
    for (i = 0; i < s->point_count; ++i) if (s->cls[i] != s->true_cls[i]) w[wrong++] = i;
    for (i = 0; i < wrong; ++i)
        for (j = 0; j < wrong; ++j) {
            const double *p = s->xyz + 3 * w[i], *q = s->xyz + 3 * w[j];
            if (i != j && s->cls[w[i]] == s->cls[w[j]] && (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) < 2.25) {
                near++;
                break;
            }
        }
    free(w);
    return wrong ? (double)near / (double)wrong : 0.0;
}

/* The misclassified fraction is the option's (binomial tolerance), the wrong class is a
 * neighbouring one, errors come in patches as asked, and the class errors change nothing else. */
static void test_class_errors(void)
{
    static const double patches[3] = {0.5, 1.0, 0.0};
    synth_city_options o;
    synth_city a, b;
    int t;
    CHECK(synth_city_scene_options(SYNTH_SCENE_TOWN, 2, &o) == 0);
    o.density = 2.0;
    o.class_error = 0.0;
    CHECK(synth_city_make(&o, &b) == 0);
    CHECK(!memcmp(b.cls, b.true_cls, b.point_count));
    for (t = 0; t < 3; ++t) {
        size_t i, wrong = 0, bad = 0, water = 0;
        double rate, tol, share;
        o.class_error = t == 2 ? 0.02 : 0.05;
        o.error_patches = patches[t];
        CHECK(synth_city_make(&o, &a) == 0);
        CHECK(a.point_count == b.point_count && !memcmp(a.xyz, b.xyz, 3 * a.point_count * sizeof(double)));
        CHECK(!memcmp(a.true_cls, b.true_cls, a.point_count));
        for (i = 0; i < a.point_count; ++i) {
            int tc = a.true_cls[i], c = a.cls[i];
            if (c == SYNTH_LAS_WATER || tc == SYNTH_LAS_WATER) water++;
            if (c == tc) continue;
            wrong++;
            /* neighbours: ground-low veg-building-other, vegetation by height, building-high veg */
            if (!((tc == 2 && (c == 3 || c == 6 || c == 1)) || (tc == 3 && (c == 2 || c == 4)) ||
                  (tc == 4 && (c == 3 || c == 5 || c == 1)) || (tc == 5 && (c == 4 || c == 6)) ||
                  (tc == 6 && (c == 5 || c == 2 || c == 1)) || (tc == 1 && (c == 2 || c == 4 || c == 6)) ||
                  (tc == 7 && (c == 1 || c == 2)))) bad++;
        }
        rate = (double)wrong / (double)a.point_count;
        tol = 5.0 * sqrt(o.class_error * (1.0 - o.class_error) / (double)a.point_count);
        share = clustered_share(&a);
        printf("metric class_error option=%.2f patches=%.1f measured=%.4f clustered=%.3f points=%zu\n", o.class_error,
               o.error_patches, rate, share, a.point_count);
        CHECKM(fabs(rate - o.class_error) < tol, "rate %.4f, tolerance %.4f", rate, tol);
        CHECK(bad == 0 && water == 0);
        if (t == 1) CHECKM(share > 0.9, "patches: %.3f clustered", share);
        if (t == 2) CHECKM(share < 0.3, "independent: %.3f clustered", share);
        synth_city_free(&a);
    }
    synth_city_free(&b);
}

/* Least-squares plane z = a x + b y + c through the points (coordinates relative to x0, y0). */
static void fit_plane(const double *xyz, const int *use, size_t n, double x0, double y0, double *a, double *b, double *c)
{
    double S[3][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}};
    size_t i;
    int r, k, j;
    for (i = 0; i < n; ++i) {
        double v[3];
        if (!use[i]) continue;
        v[0] = xyz[3 * i] - x0; v[1] = xyz[3 * i + 1] - y0; v[2] = 1.0;
        for (r = 0; r < 3; ++r) { for (k = 0; k < 3; ++k) S[r][k] += v[r] * v[k]; S[r][3] += v[r] * xyz[3 * i + 2]; }
    }
    for (k = 0; k < 3; ++k) /* Gauss-Jordan, the matrix is positive definite */
        for (r = 0; r < 3; ++r) {
            double f;
            if (r == k) continue;
            f = S[r][k] / S[k][k];
            for (j = 0; j < 4; ++j) S[r][j] -= f * S[k][j];
        }
    *a = S[0][3] / S[0][0]; *b = S[1][3] / S[1][1]; *c = S[2][3] / S[2][2];
}

/* Terrain slope as asked (clamped to 15%), relief of the asked height, ground points on it. */
static void test_terrain(void)
{
    static const double slopes[3] = {0.12, 0.3, 0.04};
    int t;
    for (t = 0; t < 3; ++t) {
        synth_city_options o;
        synth_city s;
        size_t i, n = 0, far = 0;
        int *use;
        double a, b, c, g, lo = HUGE_VAL, hi = -HUGE_VAL, want = slopes[t] < 0.15 ? slopes[t] : 0.15, pulses;
        CHECK(synth_city_scene_options(SYNTH_SCENE_TERRAIN, 11 + (unsigned)t, &o) == 0);
        o.slope = slopes[t];
        o.undulation = t == 2 ? 3.0 : 0.0;
        o.outlier_fraction = 0.0;
        o.density = t == 1 ? 1.0 : 4.0;
        CHECK(synth_city_make(&o, &s) == 0);
        use = (int *)calloc(s.point_count + 1, sizeof(int));
        for (i = 0; i < s.point_count; ++i) {
            use[i] = s.true_cls[i] == SYNTH_LAS_GROUND;
            n += (size_t)use[i];
            if (fabs(s.xyz[3 * i + 2] - synth_city_terrain_z(&s, s.xyz[3 * i], s.xyz[3 * i + 1])) > 5 * s.sigma + 0.05) far++;
        }
        CHECK(n == s.point_count && s.building_count == 0 && s.tree_count == 0 && far == 0);
        pulses = (double)n / (o.size_x * o.size_y);
        CHECKM(fabs(pulses - o.density) < 0.02 * o.density, "%.3f points per m^2 for %.1f", pulses, o.density);
        fit_plane(s.xyz, use, s.point_count, s.bounds[0], s.bounds[1], &a, &b, &c);
        g = sqrt(a * a + b * b);
        for (i = 0; i < s.point_count; ++i) {
            double r = s.xyz[3 * i + 2] - (a * (s.xyz[3 * i] - s.bounds[0]) + b * (s.xyz[3 * i + 1] - s.bounds[1]) + c);
            if (r < lo) lo = r;
            if (r > hi) hi = r;
        }
        printf("metric terrain slope=%.3f fitted=%.4f relief=%.2f residual_range=%.2f\n", o.slope, g, o.undulation, hi - lo);
        if (t < 2) {
            CHECKM(fabs(g - want) < 0.003, "slope %.4f for %.3f", g, want);
            CHECK(hi - lo < 10 * s.sigma);
        } else {
            CHECKM(fabs(g - want) < 0.06, "slope %.4f for %.3f with relief", g, want);
            CHECKM(hi - lo > 0.5 && hi - lo < 3.0 + 10 * s.sigma, "relief range %.2f", hi - lo);
        }
        free(use);
        synth_city_free(&s);
    }
}

/* Trees: crowns 3 to 20 m high of radius 2 to 6 m, points through the volume, pulses of 1 to 4
 * numbered returns, the last often on the ground; vegetation classes by height. */
static void test_trees(void)
{
    synth_city s;
    size_t i, tree_pts = 0, multi = 0, ground_last = 0, outside = 0, bad_cls = 0, bad_seq = 0, pulses_tree = 0;
    double depth_sum = 0;
    CHECK(synth_city_make_scene(SYNTH_SCENE_TREES, 4, 0, &s) == 0);
    CHECK(s.tree_count >= 5 && s.building_count == 0);
    for (i = 0; i < s.tree_count; ++i) {
        const synth_tree *T = &s.trees[i];
        CHECK(T->top >= 3.0 && T->top <= 20.0 && T->radius >= 2.0 && T->radius <= 6.0 && T->base < T->top && T->touches == -1);
    }
    for (i = 0; i < s.point_count; ++i) {
        int rn = s.returns[i] & 15, nr = s.returns[i] >> 4;
        /* the returns of one pulse are consecutive, numbered 1..n, at the same place */
        if (rn < 1 || rn > nr || nr > SYNTH_CITY_MAX_RETURNS) bad_seq++;
        if (rn > 1 && (i == 0 || s.pulse[i - 1] != s.pulse[i] || (s.returns[i - 1] & 15) != rn - 1 ||
                       fabs(s.xyz[3 * i] - s.xyz[3 * i - 3]) > 8 * s.sigma)) bad_seq++;
        if (rn == 1 && s.surface[i] == SYNTH_TREE) { pulses_tree++; if (nr >= 2) multi++; }
        if (rn == nr && nr >= 2 && s.surface[i] == SYNTH_GROUND) ground_last++;
        if (s.surface[i] == SYNTH_TREE) {
            const synth_tree *T = &s.trees[s.object[i]];
            double lo, hi, zt = synth_city_terrain_z(&s, s.xyz[3 * i], s.xyz[3 * i + 1]);
            int cls = s.true_cls[i], want = synth_veg_class(s.xyz[3 * i + 2] - zt);
            tree_pts++;
            double hag = s.xyz[3 * i + 2] - zt; /* the class is of the height before the noise */
            if (cls != want && fabs(hag - 2.0) > 5 * s.sigma && fabs(hag - 0.5) > 5 * s.sigma) bad_cls++;
            if (!synth_tree_span(T, s.xyz[3 * i], s.xyz[3 * i + 1], &lo, &hi) || s.xyz[3 * i + 2] < lo - 5 * s.sigma ||
                s.xyz[3 * i + 2] > hi + 5 * s.sigma) outside++;
            else depth_sum += hi - s.xyz[3 * i + 2];
        }
    }
    printf("metric trees points=%zu tree_points=%zu pulses=%zu multi=%.3f ground_last=%zu outside=%zu depth_mean=%.2f\n",
           s.point_count, tree_pts, pulses_tree, (double)multi / (double)(pulses_tree ? pulses_tree : 1), ground_last,
           outside, depth_sum / (double)(tree_pts ? tree_pts : 1));
    CHECK(tree_pts > 1000 && bad_seq == 0 && bad_cls == 0);
    CHECKM(multi > pulses_tree / 3, "%zu of %zu pulses into crowns have several returns", multi, pulses_tree);
    CHECKM(ground_last > pulses_tree / 5, "%zu last returns on the ground under %zu pulses", ground_last, pulses_tree);
    CHECKM(outside < tree_pts / 50, "%zu of %zu tree points outside their crown", outside, tree_pts); /* xy noise at the rim */
    CHECK(depth_sum / (double)tree_pts > 0.8); /* through the volume, not on its surface */
    synth_city_free(&s);
}

/* Inside a building footprint (world polygon, counter-clockwise), shrunk by margin. */
static int in_footprint(const synth_city_building *B, double x, double y, double margin)
{
    int k;
    for (k = 0; k < 4; ++k) {
        const double *p = B->poly[k], *q = B->poly[(k + 1) % 4];
        double ex = q[0] - p[0], ey = q[1] - p[1], len = sqrt(ex * ex + ey * ey);
        if ((ex * (y - p[1]) - ey * (x - p[0])) / len < margin) return 0;
    }
    return 1;
}

/* The town: counts in range, no point on the canal, no hard-surface return in an occlusion gap,
 * roof points on their true planes, the truth counts add up. */
static void test_town(void)
{
    synth_city s;
    size_t i, on_water = 0, in_gap = 0, roof_pts = 0, off_plane = 0, walls = 0, bpts = 0, bad_cls = 0, ground_in = 0;
    size_t edge_returns = 0;
    size_t *per_facet, facets_with_pts = 0, regions = 0;
    double sum2 = 0;
    CHECK(synth_city_make_scene(SYNTH_SCENE_TOWN, 9, 4.0, &s) == 0);
    printf("metric town points=%zu buildings=%zu units=%zu regions=%zu trees=%zu hedges=%zu cars=%zu\n", s.point_count,
           s.building_count, s.unit_count, synth_city_planar_regions(&s), s.tree_count, s.hedge_count, s.car_count);
    CHECK(s.building_count >= 20 && s.building_count <= 40 && s.tree_count >= 30 && s.hedge_count >= 10 && s.car_count >= 15);
    CHECK(s.canal == 1 && s.occlusion_count >= 10);
    for (i = 0; i < s.tree_count; ++i) if (s.trees[i].touches >= 0) regions++;
    CHECK(regions >= 4); /* trees overhanging houses */
    regions = 0;
    per_facet = (size_t *)calloc(s.facet_count + 1, sizeof(size_t));
    for (i = 0; i < s.building_count; ++i) {
        const synth_city_building *B = &s.buildings[i];
        int k, f = 0;
        for (k = 0; k < B->unit_count; ++k) {
            const synth_unit *U = &s.units[B->unit_begin + k];
            int want = U->roof == SYNTH_ROOF_HIPPED ? 4 : U->roof == SYNTH_ROOF_GABLED ? 2 : 1;
            CHECK(U->facet_count == want && U->building == (int)i && U->facet_begin == B->facet_begin + f);
            f += U->facet_count;
            if (k > 0) { /* neighbouring roofs in disjoint height ranges */
                const synth_unit *P = U - 1;
                CHECK(P->base + P->h + P->rise + 1.0 <= U->base + U->h + 1e-9 || U->base + U->h + U->rise + 1.0 <= P->base + P->h + 1e-9);
            }
        }
        CHECK(f == B->facet_count && B->roof_planes == f && B->wall_planes == 3 + B->unit_count &&
              B->planar_regions == B->roof_planes + B->wall_planes);
        regions += (size_t)B->planar_regions;
    }
    CHECK(regions == synth_city_planar_regions(&s));
    for (i = 0; i < s.point_count; ++i) {
        const double *p = s.xyz + 3 * i;
        double a, b;
        int32_t sf = s.surface[i];
        int t = s.true_cls[i];
        if (sf != SYNTH_OUTLIER && sf != SYNTH_TREE) { /* crowns on the bank may overhang the water */
            synth_box w = s.water;
            w.lx -= 10 * s.sigma; w.ly -= 10 * s.sigma;
            if (synth_box_at(&w, p[0], p[1], &a, &b)) on_water++;
        }
        if (sf >= 0 || sf == SYNTH_GROUND || sf == SYNTH_CAR) {
            size_t k;
            for (k = 0; k < s.occlusion_count; ++k) {
                double dx = p[0] - s.occlusions[k][0], dy = p[1] - s.occlusions[k][1], r = s.occlusions[k][2] - 5 * s.sigma;
                if (r > 0 && dx * dx + dy * dy < r * r) in_gap++;
            }
        }
        if (sf >= 0) {
            const synth_facet *F = &s.facets[sf];
            double d = F->plane.nx * p[0] + F->plane.ny * p[1] + F->plane.nz * p[2] + F->plane.d;
            roof_pts++;
            sum2 += d * d;
            if (fabs(d) > 6 * s.sigma) off_plane++;
            per_facet[sf]++;
            if (s.object[i] != F->building) bad_cls++;
        }
        if (sf == SYNTH_WALL) walls++;
        if ((s.returns[i] & 15) >= 2 && s.surface[i - 1] >= 0 && (sf == SYNTH_GROUND || sf >= 0)) edge_returns++;
        if (t == SYNTH_LAS_BUILDING) bpts++;
        if ((t == SYNTH_LAS_BUILDING) != (sf >= 0 || sf == SYNTH_WALL)) bad_cls++;
        if ((t == SYNTH_LAS_GROUND) != (sf == SYNTH_GROUND)) bad_cls++;
        if ((t == SYNTH_LAS_OTHER) != (sf == SYNTH_CAR)) bad_cls++;
        if ((t == SYNTH_LAS_NOISE) != (sf == SYNTH_OUTLIER)) bad_cls++;
        if ((t >= 3 && t <= 5) != (sf == SYNTH_TREE || sf == SYNTH_HEDGE)) bad_cls++;
        if (sf == SYNTH_GROUND && s.object[i] == -1) {
            size_t k;
            /* beam edge returns lie up to beam_radius inside */
            for (k = 0; k < s.building_count; ++k) if (in_footprint(&s.buildings[k], p[0], p[1], s.beam_radius + 6 * s.sigma)) ground_in++;
        }
    }
    for (i = 0; i < s.facet_count; ++i) if (per_facet[i] > 0) facets_with_pts++;
    printf("metric town roof_points=%zu rms_to_plane=%.4f sigma=%.3f walls=%zu building_points=%zu facets_with_points=%zu/%zu "
           "edge_returns=%zu\n", roof_pts, sqrt(sum2 / (double)(roof_pts ? roof_pts : 1)), s.sigma, walls, bpts,
           facets_with_pts, s.facet_count, edge_returns);
    CHECKM(on_water == 0 && in_gap == 0 && ground_in == 0, "%zu points on water, %zu in gaps, %zu ground points in buildings", on_water, in_gap, ground_in);
    CHECK(off_plane == 0 && bad_cls == 0);
    CHECK(fabs(sqrt(sum2 / (double)roof_pts) - s.sigma) < 0.1 * s.sigma);
    CHECK(walls > 0 && walls < bpts / 6); /* airborne: few wall points */
    CHECKM(edge_returns > 100 && edge_returns < roof_pts / 20, "%zu second returns below roof edges", edge_returns);
    CHECK(facets_with_pts * 100 >= s.facet_count * 95);
    free(per_facet);
    synth_city_free(&s);
}

/* The special scenes: what each contains; terrain and trees alone have no building. */
static void test_special_scenes(void)
{
    int kind;
    synth_city s;
    CHECK(synth_city_make_scene(SYNTH_SCENE_COUNT, 1, 0, &s) == -1 && s.point_count == 0 && s.xyz == NULL);
    CHECK(synth_city_make_scene(-1, 1, 0, &s) == -1);
    for (kind = 0; kind < SYNTH_SCENE_COUNT; ++kind) {
        size_t i, bclass = 0, tree_over_roof = 0, tree_pts = 0;
        psimp_pointcloud c;
        CHECK(synth_city_make_scene(kind, 21, 6.0, &s) == 0);
        c = synth_city_cloud(&s);
        CHECK(c.count == s.point_count && c.xyz == s.xyz && c.normals == NULL && c.classification == s.cls);
        for (i = 0; i < s.point_count; ++i) {
            if (s.true_cls[i] == SYNTH_LAS_BUILDING) bclass++;
            if (s.surface[i] == SYNTH_TREE) tree_pts++;
            if (s.surface[i] == SYNTH_TREE && s.building_count && in_footprint(&s.buildings[0], s.xyz[3 * i], s.xyz[3 * i + 1], 0.0))
                tree_over_roof++;
        }
        printf("metric scene=%d points=%zu buildings=%zu units=%zu regions=%zu trees=%zu\n", kind, s.point_count,
               s.building_count, s.unit_count, synth_city_planar_regions(&s), s.tree_count);
        switch (kind) {
        case SYNTH_SCENE_TERRAIN: CHECK(s.building_count == 0 && s.tree_count == 0 && bclass == 0 && s.slope == 0.12); break;
        case SYNTH_SCENE_TREE: CHECK(s.building_count == 0 && s.tree_count == 1 && bclass == 0); break;
        case SYNTH_SCENE_TREES: CHECK(s.building_count == 0 && s.tree_count >= 3 && bclass == 0); break;
        case SYNTH_SCENE_HOUSE_TREE:
            CHECK(s.building_count == 1 && s.tree_count == 1 && s.trees[0].touches == 0);
            CHECKM(tree_over_roof * 50 > tree_pts, "%zu of %zu tree points over the roof", tree_over_roof, tree_pts);
            break;
        case SYNTH_SCENE_ROW_SLOPE:
            CHECK(s.building_count == 1 && s.unit_count == 6 && s.buildings[0].row == 1 && s.slope == 0.10);
            CHECK(s.buildings[0].planar_regions == s.buildings[0].roof_planes + 9);
            for (i = 1; i < s.unit_count; ++i) { /* the row climbs the slope: bases step by 10% of the widths */
                double step = s.units[i].base - s.units[i - 1].base, want = 0.10 * 0.5 * (s.units[i].sx + s.units[i - 1].sx);
                CHECKM(fabs(fabs(step) - want) < 1e-6, "base step %.4f for %.4f", step, want);
            }
            break;
        case SYNTH_SCENE_TOWER:
        case SYNTH_SCENE_TOWER_CONE: { /* a house and a tower; the spire's points are building points of no facet */
            size_t spire = 0, bad = 0;
            const synth_unit *T = &s.units[s.unit_count - 1];
            /* the cone: inside the top with a gallery, or out past the middle of each wall */
            CHECK(kind == SYNTH_SCENE_TOWER ? T->spire_r < 0.5 * T->sx : T->spire_r > 0.5 * T->sx);
            for (i = 0; i < s.point_count; ++i)
                if (s.surface[i] == SYNTH_SPIRE) {
                    spire++;
                    bad += s.true_cls[i] != SYNTH_LAS_BUILDING || s.object[i] != s.units[s.unit_count - 1].building;
                }
            CHECK(s.building_count == 2 && s.unit_count >= 2 && s.units[s.unit_count - 1].spire >= 8.0);
            CHECKM(spire > 100 && bad == 0, "%zu spire points, %zu of them wrong", spire, bad);
            break;
        }
        default: CHECK(s.building_count >= 20 && s.building_count <= 40); break;
        }
        synth_city_free(&s);
    }
}

/* A sparse survey (1 pulse per m^2, as on the Autzen tile) and a dense one differ as asked. */
static void test_density(void)
{
    synth_city_options o;
    synth_city a, b;
    CHECK(synth_city_scene_options(SYNTH_SCENE_ROW_SLOPE, 8, &o) == 0);
    o.density = 1.0;
    o.outlier_fraction = 0.0;
    CHECK(synth_city_make(&o, &a) == 0);
    o.density = 12.0;
    CHECK(synth_city_make(&o, &b) == 0);
    CHECKM(b.point_count > 10 * a.point_count && b.point_count < 14 * a.point_count, "%zu and %zu points", a.point_count, b.point_count);
    CHECK(a.spacing == 1.0 && fabs(b.spacing - 1.0 / sqrt(12.0)) < 1e-12);
    synth_city_free(&a); synth_city_free(&b);
}

int main(void)
{
    pick_tmp_dir();
    RUN(test_building_scenes_unchanged);
    RUN(test_determinism);
    RUN(test_las_roundtrip);
    RUN(test_class_errors);
    RUN(test_terrain);
    RUN(test_trees);
    RUN(test_town);
    RUN(test_special_scenes);
    RUN(test_density);
    return TEST_END();
}
