/* tests/test_cloud.c - kd-tree, column grid, normals and plane detection (>>cloud). */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"

/* brute-force k nearest (distance, then index) */
static size_t brute_knn(const double *xyz, size_t n, const double *q, size_t k, psimp_index *idx, double *d2)
{
    size_t i, m = 0, j;
    for (i = 0; i < n; ++i) {
        double dx = xyz[3 * i] - q[0], dy = xyz[3 * i + 1] - q[1], dz = xyz[3 * i + 2] - q[2], d = dx * dx + dy * dy + dz * dz;
        if (m == k && !(d < d2[m - 1])) continue;
        if (m < k) m++;
        for (j = m - 1; j > 0 && d2[j - 1] > d; --j) { d2[j] = d2[j - 1]; idx[j] = idx[j - 1]; }
        d2[j] = d; idx[j] = (psimp_index)i;
    }
    return m;
}

static double *random_cloud(size_t n, int dups)
{
    double *xyz = (double *)malloc(n * 3 * sizeof(double));
    size_t i;
    for (i = 0; i < n; ++i) {
        if (dups && i > 10 && test_uniform() < 0.1) { memcpy(xyz + 3 * i, xyz + 3 * (i / 2), 3 * sizeof(double)); continue; }
        xyz[3 * i] = 548875.0 + test_range(-50, 50);
        xyz[3 * i + 1] = 4176972.0 + test_range(-30, 30);
        xyz[3 * i + 2] = test_uniform() < 0.5 ? test_range(0, 0.3) : test_range(0, 20);
    }
    return xyz;
}

static void test_kdtree_vs_brute(void)
{
    size_t n = 3000, t, k, i;
    double *xyz;
    psimp_kdtree T;
    test_seed(7);
    xyz = random_cloud(n, 1);
    CHECK(psimp_kdtree_build(xyz, n, NULL, &T) == PSIMP_OK);
    for (t = 0; t < 200; ++t) {
        double q[3], d2a[80], d2b[80];
        psimp_index ia[80], ib[80];
        size_t na, nb, rc, rb = 0;
        psimp_index rad[4000];
        double r = test_range(0.0, 4.0);
        if (t % 2) memcpy(q, xyz + 3 * (t * 13 % n), sizeof q);
        else { q[0] = 548875.0 + test_range(-55, 55); q[1] = 4176972.0 + test_range(-35, 35); q[2] = test_range(-1, 21); }
        k = 1 + t % 70;
        na = psimp_kdtree_knn(&T, q, k, ia, d2a);
        nb = brute_knn(xyz, n, q, k, ib, d2b);
        CHECK(na == nb);
        for (i = 0; i < na && i < nb; ++i) { /* the tree works relative to its centre: d2 to rounding */
            CHECKM(fabs(d2a[i] - d2b[i]) < 1e-7, "query %zu k %zu rank %zu: d2 %.12g vs %.12g", t, k, i, d2a[i], d2b[i]);
            CHECKM(ia[i] == ib[i] || fabs(d2b[i] - d2b[i + (i + 1 < nb)]) < 1e-7 || (i && fabs(d2b[i] - d2b[i - 1]) < 1e-7),
                   "query %zu k %zu rank %zu: %u vs %u", t, k, i, ia[i], ib[i]);
        }
        rc = psimp_kdtree_radius(&T, q, r, rad, 4000);
        for (i = 0; i < n; ++i) {
            double dx = xyz[3 * i] - q[0], dy = xyz[3 * i + 1] - q[1], dz = xyz[3 * i + 2] - q[2];
            if (dx * dx + dy * dy + dz * dz <= r * r) rb++;
        }
        CHECKM(rc == rb, "radius %zu vs %zu", rc, rb);
        for (i = 0; i < rc && i < 4000; ++i) {
            const double *p = xyz + 3 * (size_t)rad[i];
            double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
            CHECK(dx * dx + dy * dy + dz * dz <= r * r);
        }
    }
    CHECK(psimp_kdtree_knn(&T, xyz, 5, NULL, NULL) == 0);
    psimp_kdtree_free(&T);
    psimp_kdtree_free(&T);
    CHECK(psimp_kdtree_build(NULL, 0, NULL, &T) == PSIMP_OK && T.count == 0);
    CHECK(psimp_kdtree_knn(&T, xyz, 3, NULL, NULL) == 0);
    psimp_kdtree_free(&T);
    CHECK(psimp_kdtree_build(NULL, 5, NULL, &T) == PSIMP_ERR_INVALID_ARGUMENT);
    xyz[4] = NAN;
    CHECK(psimp_kdtree_build(xyz, n, NULL, &T) == PSIMP_ERR_NONFINITE && T.points == NULL);
    free(xyz);
}

/* the detection index (column grid) gives exactly the kd-tree's neighbours */
static void test_grid_vs_kdtree(void)
{
    size_t n = 4000, i, j, k = 11;
    double *xyz;
    psimp_kdtree T;
    psimp__cloud_grid G;
    test_seed(11);
    xyz = random_cloud(n, 1);
    memset(&G, 0, sizeof G);
    CHECK(psimp_kdtree_build(xyz, n, NULL, &T) == PSIMP_OK);
    CHECK(psimp__cloud_grid_build(&G, xyz, n, k) == PSIMP_OK);
    for (i = 0; i < n; i += 3) {
        psimp_index pa[16], pb[16];
        double da[16], db[16], q[3];
        size_t na, nb;
        q[0] = G.points[3 * i] + G.centre[0]; q[1] = G.points[3 * i + 1] + G.centre[1]; q[2] = G.points[3 * i + 2] + G.centre[2];
        na = psimp__cloud_grid_knn(&G, G.points + 3 * i, k, pa, da);
        nb = psimp_kdtree_knn(&T, q, k, pb, db);
        CHECK(na == nb);
        for (j = 0; j < na && j < nb; ++j) {
            CHECKM(G.order[pa[j]] == pb[j], "point %zu rank %zu", i, j);
            if (G.order[pa[j]] != pb[j]) break;
        }
    }
    { /* the detection's block search (3 x 3 columns, then rings) gives the same answers */
        size_t col, cells = G.nx * G.ny;
        for (col = 0; col < cells; col += 3) {
            size_t lo = G.start[col], hi = G.start[col + 1], ix = col % G.nx, iy = col / G.nx, rg[6], r;
            for (r = 0; r < 3; ++r) {
                size_t row = iy + r, c0 = ix > 0 ? ix - 1 : 0, c1 = ix + 1 < G.nx ? ix + 1 : G.nx - 1;
                rg[2 * r] = rg[2 * r + 1] = 0;
                if (row < 1 || row - 1 >= G.ny) continue;
                rg[2 * r] = G.start[(row - 1) * G.nx + c0];
                rg[2 * r + 1] = G.start[(row - 1) * G.nx + c1 + 1];
            }
            for (i = lo; i < hi; ++i) {
                psimp_index pa[16], pb[16];
                double da[16], db[16];
                size_t na = psimp__cloud_knn_block(&G, i, rg, k, pa, da), nb = psimp__cloud_grid_knn(&G, G.points + 3 * i, k, pb, db);
                CHECK(na == nb);
                for (j = 0; j < na && j < nb; ++j) CHECKM(pa[j] == pb[j], "block: point %zu rank %zu", i, j);
            }
        }
    }
    psimp__cloud_grid_free(&G);
    psimp_kdtree_free(&T);
    free(xyz);
}

static void test_eigen(void)
{
    double c[6] = {4, 1, 0.5, 3, 0.2, 0.01}, w[3], v[3][3], id[6] = {1, 0, 0, 1, 0, 1};
    int i, j;
    psimp__cloud_eigen3(c, w, v);
    CHECK(w[0] <= w[1] && w[1] <= w[2]);
    for (i = 0; i < 3; ++i) { /* A v = w v */
        double Av[3];
        Av[0] = c[0] * v[i][0] + c[1] * v[i][1] + c[2] * v[i][2];
        Av[1] = c[1] * v[i][0] + c[3] * v[i][1] + c[4] * v[i][2];
        Av[2] = c[2] * v[i][0] + c[4] * v[i][1] + c[5] * v[i][2];
        for (j = 0; j < 3; ++j) CHECK(fabs(Av[j] - w[i] * v[i][j]) < 1e-12);
    }
    psimp__cloud_eigen3(id, w, v);
    CHECK(w[0] == 1.0 && w[2] == 1.0);
    CHECK(!psimp__cloud_eigen3_fast(id, w, v[0])); /* degenerate: falls back to Jacobi */
    test_seed(5);
    for (i = 0; i < 2000; ++i) { /* the closed form agrees with Jacobi on random covariances */
        double m[6], wj[3], vj[3][3], wf[3], vf[3], a[3][3], dot;
        int r, c2, k;
        for (r = 0; r < 3; ++r) for (c2 = 0; c2 < 3; ++c2) a[r][c2] = test_range(-1, 1) * (r == 2 ? 0.05 : 1.0);
        m[0] = m[1] = m[2] = m[3] = m[4] = m[5] = 0;
        for (k = 0; k < 3; ++k) { /* A A^T: symmetric positive, one small direction */
            m[0] += a[0][k] * a[0][k]; m[1] += a[0][k] * a[1][k]; m[2] += a[0][k] * a[2][k];
            m[3] += a[1][k] * a[1][k]; m[4] += a[1][k] * a[2][k]; m[5] += a[2][k] * a[2][k];
        }
        psimp__cloud_eigen3(m, wj, vj);
        if (!psimp__cloud_eigen3_fast(m, wf, vf)) continue;
        dot = fabs(vf[0] * vj[0][0] + vf[1] * vj[0][1] + vf[2] * vj[0][2]);
        CHECKM(fabs(wf[0] - wj[0]) < 1e-9 * (1 + wj[2]) && dot > 1 - 1e-6, "matrix %d: %g vs %g, dot %g", i, wf[0], wj[0], dot);
    }
}

/* Majority detected label of each facet's points; checks normals (1 degree) and offsets (2 sigma). */
static void check_scene_planes(const synth_scene *s, const psimp_planes *P, double min_area)
{
    size_t f, i, found = 0, tried = 0;
    int32_t *major = (int32_t *)malloc(s->facet_count * sizeof(int32_t));
    size_t *cnt = (size_t *)calloc(P->plane_count + 1, sizeof(size_t));
    for (f = 0; f < s->facet_count; ++f) {
        const synth_facet *F = &s->facets[f];
        size_t best = 0, total = 0;
        int32_t bl = -1;
        double cx = 0, cy = 0, cz, dot, off;
        const psimp_detected_plane *D;
        major[f] = -1;
        if (F->area < min_area) continue;
        memset(cnt, 0, (P->plane_count + 1) * sizeof(size_t));
        for (i = 0; i < s->point_count; ++i)
            if (s->truth[i] == (int32_t)f) { total++; if (P->labels[i] >= 0) cnt[P->labels[i]]++; }
        for (i = 0; i < P->plane_count; ++i) if (cnt[i] > best) { best = cnt[i]; bl = (int32_t)i; }
        tried++;
        CHECKM(bl >= 0 && best * 2 > total, "facet %zu (area %.1f): %zu of %zu points in one plane", f, F->area, best, total);
        if (bl < 0) continue;
        major[f] = bl;
        D = &P->planes[bl];
        dot = D->plane.nx * F->plane.nx + D->plane.ny * F->plane.ny + D->plane.nz * F->plane.nz;
        CHECKM(dot > cos(1.0 * 3.14159265358979 / 180.0), "facet %zu: normal off by %.3f deg", f, acos(dot > 1 ? 1 : dot) * 180 / 3.14159265358979);
        for (i = 0; i < (size_t)F->vertex_count; ++i) { cx += F->xy[i][0] / F->vertex_count; cy += F->xy[i][1] / F->vertex_count; }
        cz = -(F->plane.nx * cx + F->plane.ny * cy + F->plane.d) / F->plane.nz;
        off = D->plane.nx * cx + D->plane.ny * cy + D->plane.nz * cz + D->plane.d;
        CHECKM(fabs(off) < 2.0 * s->sigma + 1e-6, "facet %zu: offset %.4f (sigma %.3f)", f, off, s->sigma);
        CHECK(D->kind == (F->sloped ? PSIMP_PLANE_SLOPED : PSIMP_PLANE_HORIZONTAL) || (F->sloped && F->plane.nz > 0.996));
        found++;
    }
    /* distinct facets get distinct planes */
    for (f = 0; f < s->facet_count; ++f)
        for (i = f + 1; i < s->facet_count; ++i)
            if (major[f] >= 0 && major[f] == major[i]) CHECKM(0, "facets %zu and %zu share plane %d", f, i, (int)major[f]);
    CHECK(found == tried && P->plane_count >= found + 1);
    { /* ground */
        size_t g = 0, gl = 0;
        for (i = 0; i < s->point_count; ++i) if (s->truth[i] == SYNTH_GROUND) { g++; if (P->labels[i] >= 0 && P->planes[P->labels[i]].kind == PSIMP_PLANE_HORIZONTAL && fabs(P->planes[P->labels[i]].centroid[2] - s->offset[2]) < 0.1) gl++; }
        CHECKM(gl * 10 > g * 9, "ground: %zu of %zu points on a ground plane", gl, g);
    }
    free(major); free(cnt);
}

static void test_planes_synthetic(void)
{
    unsigned long long seed;
    for (seed = 1; seed <= 4; ++seed) { /* 4: dense, photogrammetry-like */
        synth_options o = synth_options_default();
        synth_scene s;
        psimp_pointcloud c;
        psimp_planes P;
        size_t i;
        o.seed = seed; o.building_count = 6; o.max_levels = 3;
        o.offset_x = 548875.0; o.offset_y = 4176972.0; o.offset_z = 40.0 * (double)seed;
        if (seed == 2) { o.density = 20.0; o.sigma = 0.03; }
        if (seed == 3) { o.density = 6.0; o.rotate = 0; }
        if (seed == 4) { o.density = 120.0; o.sigma = 0.015; o.building_count = 2; o.cell = 32.0; o.wall_density = 30.0; }
        CHECK(synth_make(&o, &s) == 0);
        c = synth_cloud(&s);
        c.labels = NULL;
        CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
        CHECK(P.point_count == s.point_count);
        CHECKM(fabs(P.spacing - s.spacing) < 0.25 * s.spacing, "spacing %.3f vs %.3f", P.spacing, s.spacing);
        CHECKM(fabs(P.noise - s.sigma) < 0.35 * s.sigma, "noise %.4f vs %.4f", P.noise, s.sigma);
        check_scene_planes(&s, &P, 8.0);
        for (i = 0; i < P.plane_count; ++i) {
            const psimp_detected_plane *D = &P.planes[i];
            CHECK(fabs(D->plane.nx * D->plane.nx + D->plane.ny * D->plane.ny + D->plane.nz * D->plane.nz - 1) < 1e-9);
            CHECK(D->kind == PSIMP_PLANE_VERTICAL || D->plane.nz >= 0.0);
            CHECK(D->inlier_count >= 10 && D->rms <= P.distance_threshold);
        }
        for (i = 0; i < P.adjacency_count; ++i)
            CHECK(P.adjacency[2 * i] < P.adjacency[2 * i + 1] && P.adjacency[2 * i + 1] < P.plane_count &&
                  (i == 0 || P.adjacency[2 * i - 2] < P.adjacency[2 * i] ||
                   (P.adjacency[2 * i - 2] == P.adjacency[2 * i] && P.adjacency[2 * i - 1] < P.adjacency[2 * i + 1])));
        psimp_planes_free(&P);
        psimp_planes_free(&P);
        synth_free(&s);
    }
}

/* Sparse, noisy facades (photogrammetry sees walls at grazing angles: here 4 to 5 times the roof
 * noise, at a fraction of the roof density). With one noise figure for the whole cloud, the roofs
 * set a threshold that cut every wall into dozens of fragments (building.ply of the shared data:
 * 765 planes for 19). Each wall must come out as (mostly) one vertical plane, and the roofs as
 * before. */
static void test_planes_noisy_facades(void)
{
    int variant;
    for (variant = 0; variant < 2; ++variant) {
        synth_options o = synth_options_default();
        synth_scene s;
        psimp_pointcloud c;
        psimp_planes P;
        size_t e, i, walls = 0, whole = 0, vertical = 0, *cnt;
        o.seed = 21 + (unsigned long long)variant; o.building_count = 6; o.max_levels = 3;
        o.offset_x = 548875.0; o.offset_y = 4176972.0;
        o.density = 10.0; o.sigma = 0.03;
        o.wall_density = variant ? 2.0 : 4.0; o.wall_sigma = variant ? 0.15 : 0.12;
        CHECK(synth_make(&o, &s) == 0);
        c = synth_cloud(&s);
        c.labels = NULL;
        CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
        CHECKM(fabs(P.noise - s.sigma) < 0.35 * s.sigma, "noise %.4f vs %.4f", P.noise, s.sigma);
        CHECKM(fabs(P.facade_noise - o.wall_sigma) < 0.35 * o.wall_sigma, "facade noise %.4f vs %.4f", P.facade_noise, o.wall_sigma);
        check_scene_planes(&s, &P, 8.0);
        cnt = (size_t *)calloc(P.plane_count + 1, sizeof(size_t));
        for (e = 0; e < s.edge_count; ++e) {
            size_t total = 0, best = 0;
            int32_t bl = -1;
            memset(cnt, 0, (P.plane_count + 1) * sizeof(size_t));
            for (i = 0; i < s.point_count; ++i)
                if (s.wall[i] == (int32_t)e) { total++; if (P.labels[i] >= 0) cnt[P.labels[i]]++; }
            if (total < 40) continue;
            for (i = 0; i < P.plane_count; ++i) if (cnt[i] > best) { best = cnt[i]; bl = (int32_t)i; }
            walls++;
            if (bl >= 0 && best * 10 >= total * 7 && P.planes[bl].kind == PSIMP_PLANE_VERTICAL) whole++;
        }
        for (i = 0; i < P.plane_count; ++i) vertical += P.planes[i].kind == PSIMP_PLANE_VERTICAL;
        printf("  variant %d: %zu of %zu walls in one plane, %zu vertical planes, %zu planes\n", variant, whole, walls,
               vertical, P.plane_count);
        /* before the facade noise class: 3 of 54 and 0 of 62 walls whole, 177 and 219 vertical planes */
        CHECKM(walls >= 30 && whole * 10 >= walls * 9, "variant %d: %zu of %zu walls in one plane", variant, whole, walls);
        CHECKM(vertical <= walls, "variant %d: %zu vertical planes for %zu walls", variant, vertical, walls);
        for (i = 0; i < P.plane_count; ++i) {
            const psimp_detected_plane *D = &P.planes[i];
            CHECK(D->inlier_count >= 10);
            CHECK(D->rms <= 2.0 * (D->kind == PSIMP_PLANE_VERTICAL ? P.facade_distance_threshold : P.distance_threshold));
        }
        free(cnt);
        psimp_planes_free(&P);
        synth_free(&s);
    }
}

/* normals given by the file are used (here: exact ones) */
static void test_planes_file_normals(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_planes P;
    size_t i;
    o.seed = 5; o.building_count = 2;
    CHECK(synth_make(&o, &s) == 0);
    c = synth_cloud(&s);
    c.labels = NULL;
    c.normals = (double *)malloc(s.point_count * 3 * sizeof(double));
    for (i = 0; i < s.point_count; ++i) {
        double *n = c.normals + 3 * i;
        int t = s.truth[i];
        if (t >= 0) { n[0] = s.facets[t].plane.nx; n[1] = s.facets[t].plane.ny; n[2] = s.facets[t].plane.nz; }
        else { n[0] = 0; n[1] = 0; n[2] = t == SYNTH_GROUND ? -1.0 : 0.0; } /* flipped: must be re-oriented */
    }
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
    check_scene_planes(&s, &P, 8.0);
    psimp_planes_free(&P);
    free(c.normals);
    synth_free(&s);
}

static void test_estimate_normals(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    double *nrm, *pl;
    size_t i, good = 0, roof = 0;
    psimp_result r;
    o.seed = 17; o.building_count = 2; o.sigma = 0.02;
    CHECK(synth_make(&o, &s) == 0);
    c = synth_cloud(&s);
    nrm = (double *)malloc(s.point_count * 3 * sizeof(double));
    pl = (double *)malloc(s.point_count * sizeof(double));
    CHECK(psimp_pointcloud_estimate_normals(&c, 0, PSIMP_ORIENT_UP, NULL, nrm, pl) == PSIMP_OK);
    for (i = 0; i < s.point_count; ++i) {
        const psimp_plane3 *t;
        if (s.truth[i] < 0) continue;
        t = &s.facets[s.truth[i]].plane;
        roof++;
        CHECK(nrm[3 * i + 2] >= 0.0 && pl[i] >= 0.0 && pl[i] <= 1.0);
        if (nrm[3 * i] * t->nx + nrm[3 * i + 1] * t->ny + nrm[3 * i + 2] * t->nz > cos(10.0 * 3.14159265358979 / 180.0)) good++;
    }
    CHECKM(good * 10 > roof * 9, "%zu of %zu roof normals within 10 degrees", good, roof);
    FAULT_INJECT(r, r = psimp_pointcloud_estimate_normals(&c, 8, PSIMP_ORIENT_NONE, NULL, nrm, NULL));
    CHECK(psimp_pointcloud_estimate_normals(&c, 8, 0, NULL, NULL, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    free(nrm); free(pl);
    synth_free(&s);
}

static void test_determinism(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_planes A, B;
    o.seed = 9; o.building_count = 3;
    CHECK(synth_make(&o, &s) == 0);
    c = synth_cloud(&s);
    CHECK(psimp_planes_detect(&c, NULL, &A) == PSIMP_OK);
    CHECK(psimp_planes_detect(&c, NULL, &B) == PSIMP_OK);
    CHECK(A.plane_count == B.plane_count && A.adjacency_count == B.adjacency_count);
    CHECK(memcmp(A.labels, B.labels, A.point_count * sizeof(int32_t)) == 0);
    CHECK(A.plane_count == B.plane_count && memcmp(A.planes, B.planes, A.plane_count * sizeof(psimp_detected_plane)) == 0);
    CHECK(A.adjacency_count == B.adjacency_count && memcmp(A.adjacency, B.adjacency, A.adjacency_count * 2 * sizeof(psimp_index)) == 0);
    psimp_planes_free(&A);
    psimp_planes_free(&B);
    synth_free(&s);
}

static int cancel_at_planes(void *user, const char *stage, double f)
{
    (void)f;
    ++*(int *)user;
    return strcmp(stage, "planes") == 0;
}

static void test_faults_and_cancel(void)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_planes P;
    psimp_plane_options po = psimp_plane_options_default();
    psimp_result r;
    int calls = 0;
    o.seed = 3; o.building_count = 1; o.density = 2.0; o.cell = 31.0;
    CHECK(synth_make(&o, &s) == 0);
    c = synth_cloud(&s);
    FAULT_INJECT(r, (r = psimp_planes_detect(&c, NULL, &P), psimp_planes_free(&P)));
    po.progress = cancel_at_planes; po.progress_user = &calls;
    CHECK(psimp_planes_detect(&c, &po, &P) == PSIMP_ERR_CANCELLED);
    CHECK(calls >= 2 && P.labels == NULL && P.planes == NULL && P.plane_count == 0);
    psimp_planes_free(&P);
    synth_free(&s);
}

static void test_degenerate(void)
{
    double xyz[3 * 200];
    psimp_pointcloud c;
    psimp_planes P;
    psimp_plane_options po = psimp_plane_options_default();
    size_t i;
    memset(&c, 0, sizeof c);
    c.xyz = xyz;
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK && P.plane_count == 0 && P.labels == NULL);
    psimp_planes_free(&P);
    xyz[0] = 548875.0; xyz[1] = 4176972.0; xyz[2] = 3.0;
    c.count = 1;
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK && P.plane_count == 0 && P.labels && P.labels[0] == -1);
    psimp_planes_free(&P);
    for (i = 0; i < 200; ++i) { xyz[3 * i] = 548875.0 + 0.1 * (double)i; xyz[3 * i + 1] = 4176972.0 - 0.05 * (double)i; xyz[3 * i + 2] = 1.0 + 0.02 * (double)i; }
    c.count = 200; /* collinear */
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
    for (i = 0; i < P.plane_count; ++i) CHECK(psimp__isfinite(P.planes[i].plane.d) && psimp__isfinite(P.planes[i].rms));
    psimp_planes_free(&P);
    for (i = 0; i < 200; ++i) { xyz[3 * i] = 1.0; xyz[3 * i + 1] = 2.0; xyz[3 * i + 2] = 3.0; }
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK); /* all duplicates */
    for (i = 0; i < P.plane_count; ++i) CHECK(psimp__isfinite(P.planes[i].plane.d));
    psimp_planes_free(&P);
    for (i = 0; i < 200; ++i) { xyz[3 * i] = (double)(i % 20); xyz[3 * i + 1] = (double)(i / 20); xyz[3 * i + 2] = 5.0; }
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK); /* exact grid, no noise */
    CHECK(P.plane_count == 1 && P.planes[0].inlier_count == 200 && P.planes[0].kind == PSIMP_PLANE_HORIZONTAL);
    CHECK(P.plane_count == 1 && fabs(P.planes[0].plane.d + 5.0) < 1e-9 && P.planes[0].plane.nz > 0.999999);
    psimp_planes_free(&P);
    for (i = 0; i < 200; ++i) { xyz[3 * i] = (double)(i % 20); xyz[3 * i + 1] = 0.0; xyz[3 * i + 2] = (double)(i / 20); }
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK); /* a vertical wall, zero extent in y */
    CHECK(P.plane_count == 1 && P.plane_count && P.planes[0].kind == PSIMP_PLANE_VERTICAL);
    psimp_planes_free(&P);
    xyz[7] = INFINITY;
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_ERR_NONFINITE && P.labels == NULL);
    CHECK(psimp_planes_detect(NULL, NULL, &P) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_planes_detect(&c, NULL, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    c.xyz = NULL;
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_ERR_INVALID_ARGUMENT);
    c.xyz = xyz; xyz[7] = 0.0;
    po.distance_threshold = -1.0;
    CHECK(psimp_planes_detect(&c, &po, &P) == PSIMP_ERR_INVALID_ARGUMENT);
    psimp_planes_free(&P);
}

int main(void)
{
    RUN(test_kdtree_vs_brute);
    RUN(test_grid_vs_kdtree);
    RUN(test_eigen);
    RUN(test_planes_synthetic);
    RUN(test_planes_noisy_facades);
    RUN(test_planes_file_normals);
    RUN(test_estimate_normals);
    RUN(test_determinism);
    RUN(test_faults_and_cancel);
    RUN(test_degenerate);
    return TEST_END();
}
