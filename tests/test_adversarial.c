/* tests/test_adversarial.c - inputs built to break the library: coordinates near 1e15, segments
 * of 1e-12 m, a million collinear points, every point on one plane, every point identical, a
 * LAS header claiming 4 billion points over 10, graph cuts with infinite, NaN or negative
 * weights, empty inputs, a single point. Every call must return a result code (no crash, no
 * hang, nothing leaked: RUN counts live blocks), and a result that succeeds must pass its
 * checker (psimp_partition_check, psimp_mesh_check). Also the time budgets and the cancel of
 * every long stage: a budget of 1e-9 s and a callback that cancels end each stage with
 * PSIMP_ERR_LIMIT / PSIMP_ERR_CANCELLED, outputs zeroed. */
#include "test.h"
/* Record the largest single request: a lying header must not make a huge allocation. */
static size_t adv_max_alloc;
static void *adv_malloc(void *ctx, size_t n) { if (n > adv_max_alloc) adv_max_alloc = n; return test_malloc(ctx, n); }
static void *adv_realloc(void *ctx, void *p, size_t o, size_t n) { if (n > adv_max_alloc) adv_max_alloc = n; return test_realloc(ctx, p, o, n); }
#undef POLYSIMP_MALLOC
#undef POLYSIMP_REALLOC
#define POLYSIMP_MALLOC(ctx, size) adv_malloc((ctx), (size))
#define POLYSIMP_REALLOC(ctx, ptr, old_size, new_size) adv_realloc((ctx), (ptr), (old_size), (new_size))
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"
#include "fuzz/io_samples.h"

/* The mesh passes psimp_mesh_check (no index error, no degenerate or non-manifold face). */
static void check_mesh(const psimp_mesh *m, const char *what)
{
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    psimp_mesh_check_report cr;
    psimp_result r = psimp_mesh_check(m, &co, &cr);
    CHECKM(r == PSIMP_OK, "%s: mesh_check returned %s", what, psimp_result_string(r));
    if (r == PSIMP_OK)
        CHECKM(cr.valid, "%s: mesh of %zu faces has %zu problems (first kind %d)", what, cr.faces, cr.problem_count,
               cr.problem_count ? cr.problems[0].kind : 0);
}

static int mesh_zeroed(const psimp_mesh *m)
{
    return m->vertex_count == 0 && m->face_count == 0 && m->positions == NULL && m->face_offsets == NULL &&
           m->face_indices == NULL && m->face_group == NULL && m->groups == NULL && m->group_count == 0;
}

/* psimp_reconstruct with and without roles; returns the result with roles. */
static psimp_result reconstruct_both(const psimp_pointcloud *c, const char *what, int expect_ok)
{
    psimp_result r0 = PSIMP_OK;
    int roles;
    for (roles = 0; roles < 2; ++roles) {
        psimp_reconstruct_options o = psimp_reconstruct_options_default();
        psimp_reconstruct_report rep;
        psimp_mesh m;
        psimp_result r;
        o.no_roles = !roles;
        r = psimp_reconstruct(c, &o, &m, &rep);
        printf("  %s (roles %d): %s%s%s, %zu faces\n", what, roles, psimp_result_string(r),
               rep.failed_stage ? " at " : "", rep.failed_stage ? rep.failed_stage : "", m.face_count);
        if (r == PSIMP_OK) check_mesh(&m, what);
        else {
            CHECK(mesh_zeroed(&m));
            CHECKM(rep.failed_stage != NULL, "%s: failure without a stage name", what);
        }
        if (expect_ok) CHECKM(r == PSIMP_OK, "%s (roles %d): %s", what, roles, psimp_result_string(r));
        psimp_mesh_free(&m);
        if (roles) r0 = r;
    }
    return r0;
}

static psimp_pointcloud view(double *xyz, size_t n)
{
    psimp_pointcloud c;
    memset(&c, 0, sizeof c);
    c.count = n;
    c.xyz = xyz;
    return c;
}

/* Kinetic partition (then simplification) of the segments: a result code, and a valid partition
 * when it succeeds. */
static psimp_result kinetic_and_simplify(const psimp_segment2 *s, size_t n, const char *what)
{
    psimp_partition p;
    psimp_result r = psimp_kinetic_partition(s, n, NULL, &p, NULL);
    printf("  %s: kinetic %s, %zu faces\n", what, psimp_result_string(r), p.face_count);
    if (r == PSIMP_OK) {
        psimp_result rs;
        CHECKM(psimp_partition_check(&p, 0, NULL) == PSIMP_OK, "%s: kinetic output invalid", what);
        rs = psimp_simplify(&p, NULL, NULL);
        printf("  %s: simplify %s, %zu faces\n", what, psimp_result_string(rs), p.face_count);
        CHECKM(psimp_partition_check(&p, PSIMP_SIMPLIFY_TOLERANCE, NULL) == PSIMP_OK, "%s: simplified partition invalid", what);
    } else {
        CHECK(p.face_count == 0 && p.faces == NULL && p.lines == NULL);
    }
    psimp_partition_free(&p);
    return r;
}

/* A small scene of buildings moved by `offset` in x and y. Near 1e15 a double resolves 0.125 m:
 * the library must either work at that precision or refuse with a clear error. */
static void test_far_coordinates(void)
{
    static const double offsets[4] = {5e5, 1e9, 1e12, 1e15};
    int k;
    for (k = 0; k < 4; ++k) {
        synth_options so = synth_options_default();
        synth_scene s;
        psimp_pointcloud c;
        char what[64];
        psimp_segment2 seg[4];
        so.seed = 11;
        so.building_count = 2;
        so.offset_x = offsets[k];
        so.offset_y = -offsets[k];
        CHECK(synth_make(&so, &s) == 0);
        c = synth_cloud(&s);
        c.labels = NULL;
        snprintf(what, sizeof what, "offset %g", offsets[k]);
        if (offsets[k] < PSIMP_RECONSTRUCT_MAX_COORDINATE) {
            reconstruct_both(&c, what, 1);
        } else { /* refused, with the reason */
            psimp_reconstruct_report rep;
            psimp_mesh m;
            CHECK(psimp_reconstruct(&c, NULL, &m, &rep) == PSIMP_ERR_TOO_LARGE);
            CHECK(mesh_zeroed(&m) && rep.failed_stage && strcmp(rep.failed_stage, "input") == 0);
            CHECK(strstr(rep.diag.message, "2^43") != NULL);
        }
        synth_free(&s);
        /* a square of segments there */
        seg[0].x0 = offsets[k];        seg[0].y0 = offsets[k];        seg[0].x1 = offsets[k] + 10; seg[0].y1 = offsets[k];
        seg[1].x0 = offsets[k] + 10;   seg[1].y0 = offsets[k];        seg[1].x1 = offsets[k] + 10; seg[1].y1 = offsets[k] + 10;
        seg[2].x0 = offsets[k] + 10;   seg[2].y0 = offsets[k] + 10;   seg[2].x1 = offsets[k];      seg[2].y1 = offsets[k] + 10;
        seg[3].x0 = offsets[k] + 3;    seg[3].y0 = offsets[k] + 1;    seg[3].x1 = offsets[k] + 7;  seg[3].y1 = offsets[k] + 8;
        CHECK(kinetic_and_simplify(seg, 4, what) == PSIMP_OK);
    }
}

/* Segments of 1e-12 m alone, among normal ones, and a scene whose whole extent is 1e-12 m. */
static void test_tiny_segments(void)
{
    psimp_segment2 s[40];
    size_t i, n = 0;
    for (i = 0; i < 20; ++i) {
        s[n].x0 = 3.0 + 0.1 * (double)i; s[n].y0 = 2.0;
        s[n].x1 = s[n].x0 + 1e-12 * cos((double)i); s[n].y1 = 2.0 + 1e-12 * sin((double)i);
        n++;
    }
    CHECK(kinetic_and_simplify(s, n, "20 segments of 1e-12 m") != PSIMP_ERR_INTERNAL);
    for (i = 0; i < 10; ++i) {
        s[n].x0 = 0.0; s[n].y0 = (double)i; s[n].x1 = 10.0; s[n].y1 = (double)i + 0.3;
        n++;
    }
    CHECK(kinetic_and_simplify(s, n, "1e-12 m segments among 10 long ones") == PSIMP_OK);
    /* a scene of 1e-12 m: the frame scale is tiny but the kinetic must answer */
    for (i = 0; i < 10; ++i) {
        s[i].x0 = 1e-12 * (double)i; s[i].y0 = 0.0; s[i].x1 = 1e-12 * (double)i + 0.5e-12; s[i].y1 = 1e-12;
    }
    CHECK(kinetic_and_simplify(s, 10, "a scene 1e-12 m across") != PSIMP_ERR_INTERNAL);
}

/* A million points on one line (a horizontal one, and a sloped one in 3D). */
static void test_million_collinear(void)
{
    size_t n = 1000000, i;
    double *xyz = (double *)malloc(3 * n * sizeof(double));
    psimp_pointcloud c;
    if (!xyz) { CHECK(0); return; }
    for (i = 0; i < n; ++i) {
        xyz[3 * i] = 0.01 * (double)i;
        xyz[3 * i + 1] = 0.005 * (double)i;
        xyz[3 * i + 2] = 1.0 + 0.001 * (double)i;
    }
    c = view(xyz, n);
    reconstruct_both(&c, "a million collinear points", 0);
    free(xyz);
}

/* Every point on one plane: a flat grid, a tilted grid, a vertical wall of points. */
static void test_one_plane(void)
{
    size_t n = 0, i, j;
    double *xyz = (double *)malloc(3 * 4900 * sizeof(double));
    psimp_pointcloud c;
    int kind;
    if (!xyz) { CHECK(0); return; }
    for (kind = 0; kind < 3; ++kind) {
        n = 0;
        for (i = 0; i < 70; ++i)
            for (j = 0; j < 70; ++j) {
                double u = 0.3 * (double)i, v = 0.3 * (double)j;
                xyz[3 * n] = kind == 2 ? u : u;
                xyz[3 * n + 1] = kind == 2 ? 5.0 : v;
                xyz[3 * n + 2] = kind == 0 ? 4.0 : kind == 1 ? 2.0 + 0.3 * u + 0.2 * v : v;
                n++;
            }
        c = view(xyz, n);
        reconstruct_both(&c, kind == 0 ? "flat plane" : kind == 1 ? "tilted plane" : "vertical plane", 0);
    }
    free(xyz);
}

/* Every point identical; a single point; no point; two points. */
static void test_identical_single_empty(void)
{
    double *xyz = (double *)malloc(3 * 1000 * sizeof(double));
    psimp_pointcloud c;
    psimp_planes P;
    size_t i;
    if (!xyz) { CHECK(0); return; }
    for (i = 0; i < 1000; ++i) { xyz[3 * i] = 5.0; xyz[3 * i + 1] = -7.0; xyz[3 * i + 2] = 12.0; }
    c = view(xyz, 1000);
    reconstruct_both(&c, "1000 identical points", 0);
    CHECK(psimp_planes_detect(&c, NULL, &P) >= PSIMP_ERR_LIMIT);
    psimp_planes_free(&P);
    c = view(xyz, 1);
    reconstruct_both(&c, "one point", 0);
    c = view(xyz, 2);
    reconstruct_both(&c, "two points", 0);
    c = view(NULL, 0);
    reconstruct_both(&c, "no point", 0);
    c = view(xyz, 0);
    reconstruct_both(&c, "no point (array given)", 0);
    free(xyz);
    CHECK(kinetic_and_simplify(NULL, 0, "no segment") == PSIMP_OK);
    {
        psimp_segment2 one = {1, 1, 1, 1};
        CHECK(kinetic_and_simplify(&one, 1, "one zero-length segment") != PSIMP_ERR_INTERNAL);
    }
}

/* LAS headers claiming 4 billion points over 10 real ones: a clear error, fast, and no
 * allocation beyond what the bytes can hold. */
static void test_las_lying_count(void)
{
    double xyz[30];
    unsigned char cls[10];
    int minor;
    size_t i;
    for (i = 0; i < 10; ++i) {
        xyz[3 * i] = 500000.0 + (double)i; xyz[3 * i + 1] = 5000000.0 + 2.0 * (double)i; xyz[3 * i + 2] = 100.0;
        cls[i] = 2;
    }
    for (minor = 2; minor <= 4; minor += 2) {
        sb b = {NULL, 0, 0};
        psimp_pointcloud c;
        psimp_diag d;
        psimp_result r;
        if (minor == 4) sample_las(&b, 4, 6, 10, xyz, cls, 0, 0, 4000000000ull);
        else sample_las(&b, 2, 1, 10, xyz, cls, 0, 4000000000u, 0);
        adv_max_alloc = 0;
        memset(&d, 0, sizeof d);
        r = psimp_pointcloud_read_memory(b.p, b.n, PSIMP_FORMAT_LAS, NULL, &c, &d);
        printf("  LAS 1.%d claiming 4e9 points over 10: %s (%s), largest allocation %zu bytes\n", minor,
               psimp_result_string(r), d.message, adv_max_alloc);
        CHECK(r == PSIMP_ERR_PARSE);
        CHECK(d.message[0] != 0);
        CHECK(c.count == 0 && c.xyz == NULL);
        CHECKM(adv_max_alloc <= 16 * b.n + 4096, "allocated %zu bytes for a file of %zu", adv_max_alloc, b.n);
        psimp_pointcloud_free(&c);
        sb_free(&b);
    }
}

/* Graph cuts with infinite, NaN and negative weights, through the API and the text reader. */
static void test_graphcut_weights(void)
{
    static const double bad[5] = {0.0, 0.0, -1.0, 0.0, 0.0};
    double unary[6] = {1, 2, 2, 1, 0.5, 0.5};
    psimp_index edges[4] = {0, 1, 1, 2};
    double w[2];
    psimp_index lab[3];
    psimp_graphcut_problem pr;
    double eb, ea;
    int k;
    double vals[5];
    vals[0] = HUGE_VAL; vals[1] = -HUGE_VAL; vals[2] = bad[2]; vals[3] = 0.0 * HUGE_VAL; vals[4] = 1e308;
    memset(&pr, 0, sizeof pr);
    pr.node_count = 3; pr.label_count = 2; pr.edge_count = 2;
    pr.unary_dense = unary;
    pr.edge_nodes = edges;
    pr.edge_weights = w;
    for (k = 0; k < 5; ++k) {
        psimp_result r;
        w[0] = vals[k]; w[1] = 1.0;
        lab[0] = lab[1] = lab[2] = PSIMP_NONE;
        r = psimp_graphcut_expand(&pr, NULL, lab, &eb, &ea);
        printf("  graph cut, edge weight %g: %s\n", vals[k], psimp_result_string(r));
        /* a negative Potts weight is a term that is not regular: truncated for each move (see
         * psimp_graphcut_expand), so the run succeeds and the energy does not rise; a finite
         * weight whose energy overflows is refused like an infinite one */
        if (k == 2) CHECK(r == PSIMP_OK);
        else if (k == 4) CHECK(r == PSIMP_OK || r == PSIMP_ERR_NONFINITE);
        else CHECKM(r == PSIMP_ERR_NONFINITE, "weight %g gave %s", vals[k], psimp_result_string(r));
        if (r != PSIMP_OK) CHECK(lab[0] == PSIMP_NONE && eb == 0 && ea == 0);
        else CHECK(ea <= eb && lab[0] < 2 && lab[1] < 2 && lab[2] < 2 && ea == psimp_graphcut_energy(&pr, lab));
    }
    /* unaries: NaN and -inf rejected, +inf forbids, negative costs are fine (a shift) */
    w[0] = w[1] = 1.0;
    for (k = 0; k < 4; ++k) {
        psimp_result r;
        double u[6] = {1, 2, 2, 1, 0.5, 0.5};
        u[2] = k == 0 ? HUGE_VAL : k == 1 ? -HUGE_VAL : k == 2 ? 0.0 * HUGE_VAL : -5.0;
        pr.unary_dense = u;
        lab[0] = lab[1] = lab[2] = PSIMP_NONE;
        r = psimp_graphcut_expand(&pr, NULL, lab, &eb, &ea);
        printf("  graph cut, unary %g: %s\n", u[2], psimp_result_string(r));
        if (k == 0 || k == 3) { CHECK(r == PSIMP_OK); if (k == 0) CHECK(lab[1] == 1); }
        else CHECK(r == PSIMP_ERR_NONFINITE);
    }
    /* every label forbidden for a node */
    {
        double u[6] = {1, 2, HUGE_VAL, HUGE_VAL, 0.5, 0.5};
        pr.unary_dense = u;
        lab[0] = lab[1] = lab[2] = PSIMP_NONE;
        CHECK(psimp_graphcut_expand(&pr, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
    }
    /* max-flow directly */
    {
        psimp_maxflow mf;
        psimp_index first;
        CHECK(psimp_maxflow_init(&mf, 2, 1, NULL) == PSIMP_OK);
        CHECK(psimp_maxflow_add_node(&mf, 2, &first) == PSIMP_OK);
        CHECK(psimp_maxflow_add_edge(&mf, 0, 1, HUGE_VAL, 0) == PSIMP_ERR_NONFINITE);
        CHECK(psimp_maxflow_add_edge(&mf, 0, 1, 0.0 * HUGE_VAL, 0) == PSIMP_ERR_NONFINITE);
        CHECK(psimp_maxflow_add_edge(&mf, 0, 1, -1.0, 0) == PSIMP_ERR_INVALID_ARGUMENT);
        CHECK(psimp_maxflow_add_tweights(&mf, 0, HUGE_VAL, 0) == PSIMP_ERR_NONFINITE);
        CHECK(psimp_maxflow_add_tweights(&mf, 0, -3.0, 1.0) == PSIMP_OK);
        CHECK(psimp_maxflow_add_edge(&mf, 0, 1, 1e308, 1e308) == PSIMP_OK);
        CHECK(psimp_maxflow_add_tweights(&mf, 1, 1e308, -1e308) == PSIMP_OK);
        CHECK(psimp_maxflow_solve(&mf, NULL) != PSIMP_ERR_INTERNAL);
        psimp_maxflow_free(&mf);
    }
    /* the text reader */
    {
        static const char *const texts[6] = {
            "nodes 2 labels 2 edges 1\n0 1\n1 0\n0 1 inf\n",
            "nodes 2 labels 2 edges 1\n0 1\n1 0\n0 1 nan\n",
            "nodes 2 labels 2 edges 1\n0 1\n1 0\n0 1 -2\n",
            "nodes 2 labels 2 edges 1\nnan 1\n1 0\n0 1 1\n",
            "nodes 2 labels 2 edges 1\n-inf 1\n1 0\n0 1 1\n",
            "nodes 2 labels 2 edges 1\ninf inf\n1 0\n0 1 1\n"};
        for (k = 0; k < 6; ++k) {
            psimp_graphcut_text t;
            psimp_diag d;
            psimp_result r = psimp_graphcut_parse_text(texts[k], strlen(texts[k]), NULL, &t, &d);
            printf("  graph-cut text %d: %s\n", k, psimp_result_string(r));
            if (r == PSIMP_OK) {
                psimp_index l2[2] = {PSIMP_NONE, PSIMP_NONE};
                psimp_result re = psimp_graphcut_expand(&t.problem, NULL, l2, NULL, NULL);
                printf("    expand: %s\n", psimp_result_string(re));
                CHECK(k == 5 ? re == PSIMP_ERR_INVALID_ARGUMENT : re == PSIMP_OK); /* 5: no label allowed */
            } else {
                CHECK(t.unary == NULL && t.edge_nodes == NULL);
                CHECK(d.message[0] != 0);
            }
            psimp_graphcut_text_free(&t);
        }
    }
}

/* Options that would make a loop run for ever: a step ratio next to 1 in the simplification, a
 * morphological window of 1e300 m in the ground filter. */
static void test_endless_options(void)
{
    psimp_segment2 s[3] = {{0, 0, 10, 0.1}, {0, 5, 10, 5.2}, {3, -2, 3.1, 8}};
    psimp_partition p;
    psimp_simplify_options so = psimp_simplify_options_default();
    psimp_ground_options go = psimp_ground_options_default();
    double xyz[3 * 400];
    uint8_t cls[400];
    psimp_pointcloud c;
    size_t i;
    CHECK(psimp_kinetic_partition(s, 3, NULL, &p, NULL) == PSIMP_OK);
    so.r = 1.0 - 1e-12;
    CHECK(psimp_simplify(&p, &so, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_partition_check(&p, 0.0, NULL) == PSIMP_OK);
    so.r = 0.99; /* 2,900 steps a descent: allowed */
    so.max_rounds = 2;
    CHECK(psimp_simplify(&p, &so, NULL) == PSIMP_OK);
    psimp_partition_free(&p);
    for (i = 0; i < 400; ++i) {
        xyz[3 * i] = (double)(i % 20); xyz[3 * i + 1] = (double)(i / 20);
        xyz[3 * i + 2] = (i % 20 > 8 && i % 20 < 12 && i / 20 > 8 && i / 20 < 12) ? 6.0 : 0.0;
    }
    c = view(xyz, 400);
    go.max_window = 1e300;
    CHECK(psimp_ground_filter(&c, &go, cls) == PSIMP_OK);
    CHECK(cls[0] == 2 && cls[10 * 20 + 10] == 1);
}

/* ---- time budgets and cancels ---- */
typedef struct stage_log { const char *cancel; char seen[16][16]; int nseen; } stage_log;
/* Cancels at the first report of stage `cancel` (NULL: never; "*": at once), logs the stages. */
static int stage_cb(void *user, const char *stage, double f)
{
    stage_log *L = (stage_log *)user;
    int i;
    (void)f;
    for (i = 0; i < L->nseen; ++i) if (strcmp(L->seen[i], stage) == 0) break;
    if (i == L->nseen && L->nseen < 16) { snprintf(L->seen[L->nseen], 16, "%s", stage); L->nseen++; }
    if (!L->cancel) return 0;
    return strcmp(L->cancel, "*") == 0 || strcmp(L->cancel, stage) == 0;
}
static int seen(const stage_log *L, const char *stage)
{
    int i;
    for (i = 0; i < L->nseen; ++i) if (strcmp(L->seen[i], stage) == 0) return 1;
    return 0;
}

#define TINY_BUDGET 1e-9

static void test_stage_budgets(void)
{
    synth_options so = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_plane_options po = psimp_plane_options_default();
    psimp_planes P, Pb;
    psimp_segment_set S;
    psimp_kinetic_options ko = psimp_kinetic_options_default();
    psimp_partition part, pk, q;
    psimp_simplify_options sio = psimp_simplify_options_default();
    psimp_lift_options lo = psimp_lift_options_default();
    psimp_mesh m;
    psimp_diag d;
    stage_log L;
    int mode;
    so.seed = 5;
    so.building_count = 2;
    CHECK(synth_make(&so, &s) == 0);
    c = synth_cloud(&s);
    c.labels = NULL;
    for (mode = 0; mode < 2; ++mode) { /* 0: tiny budget -> LIMIT; 1: cancel -> CANCELLED */
        psimp_result want = mode ? PSIMP_ERR_CANCELLED : PSIMP_ERR_LIMIT;
        memset(&L, 0, sizeof L);
        L.cancel = "*";
        po = psimp_plane_options_default();
        if (mode) { po.progress = stage_cb; po.progress_user = &L; } else po.time_budget = TINY_BUDGET;
        CHECK(psimp_planes_detect(&c, &po, &Pb) == want);
        CHECK(Pb.plane_count == 0 && Pb.planes == NULL && Pb.labels == NULL);
        psimp_planes_free(&Pb);
    }
    CHECK(psimp_planes_detect(&c, NULL, &P) == PSIMP_OK);
    CHECK(psimp_segments_extract(&c, &P, NULL, &S) == PSIMP_OK);
    CHECK(S.count > 4);
    CHECK(psimp_kinetic_partition(S.segments, S.count, NULL, &pk, NULL) == PSIMP_OK);
    for (mode = 0; mode < 2; ++mode) {
        psimp_result want = mode ? PSIMP_ERR_CANCELLED : PSIMP_ERR_LIMIT;
        psimp_result r;
        memset(&L, 0, sizeof L);
        L.cancel = "*";
        ko = psimp_kinetic_options_default();
        sio = psimp_simplify_options_default();
        lo = psimp_lift_options_default();
        if (mode) {
            ko.progress = sio.progress = lo.progress = stage_cb;
            ko.progress_user = sio.progress_user = lo.progress_user = &L;
        } else {
            ko.time_budget = sio.time_budget = lo.time_budget = TINY_BUDGET;
        }
        memset(&d, 0, sizeof d);
        CHECK(psimp_kinetic_partition(S.segments, S.count, &ko, &part, &d) == want);
        CHECK(part.face_count == 0 && part.faces == NULL && part.lines == NULL);
        if (!mode) CHECK(strstr(d.message, "time budget") != NULL);
        psimp_partition_free(&part);
        /* simplify: stops after its first round, the partition valid */
        CHECK(psimp_partition_copy(&pk, &q) == PSIMP_OK);
        CHECK(psimp_simplify(&q, &sio, NULL) == want);
        CHECK(psimp_partition_check(&q, PSIMP_SIMPLIFY_TOLERANCE, NULL) == PSIMP_OK);
        /* the lift (label + mesh), and each half alone */
        r = psimp_lift_from_detection(&c, &P, &S, &q, &lo, &m, NULL);
        CHECKM(r == want, "lift gave %s", psimp_result_string(r));
        CHECK(mesh_zeroed(&m));
        psimp_mesh_free(&m);
        {
            psimp_lift_input in;
            psimp_lift_labelling lab;
            psimp_lift_options l0 = psimp_lift_options_default();
            psimp_plane3 *pl = (psimp_plane3 *)malloc((P.plane_count + 1) * sizeof(psimp_plane3));
            size_t k;
            for (k = 0; k < P.plane_count; ++k) pl[k] = P.planes[k].plane;
            memset(&in, 0, sizeof in);
            in.partition = &q;
            in.point_count = c.count;
            in.xyz = c.xyz;
            in.point_planes = P.labels;
            in.plane_count = P.plane_count;
            in.planes = pl;
            CHECK(psimp_lift_label(&in, &lo, &lab) == want);
            CHECK(lab.face_label == NULL && lab.face_count == 0);
            psimp_lift_labelling_free(&lab);
            CHECK(psimp_lift_label(&in, &l0, &lab) == PSIMP_OK);
            CHECK(psimp_lift_mesh(&q, &lab, &lo, &m, NULL) == want);
            CHECK(mesh_zeroed(&m));
            psimp_mesh_free(&m);
            psimp_lift_labelling_free(&lab);
            free(pl);
        }
        if (mode) CHECK(seen(&L, "kinetic") && seen(&L, "simplify") && seen(&L, "lift"));
        psimp_partition_free(&q);
    }
    psimp_partition_free(&pk);
    psimp_segment_set_free(&S);
    psimp_planes_free(&P);
    synth_free(&s);
}

/* A graph cut on a 40 x 40 grid of 4 labels: budget, cancel, and the labels given back. */
static void test_graphcut_budget(void)
{
    size_t W = 40, n = W * W, i, j, e = 0;
    double *u = (double *)malloc(n * 4 * sizeof(double));
    psimp_index *en = (psimp_index *)malloc(4 * n * sizeof(psimp_index));
    psimp_index *lab = (psimp_index *)malloc(n * sizeof(psimp_index));
    psimp_graphcut_problem pr;
    psimp_graphcut_options go;
    stage_log L;
    double eb = 1, ea = 1;
    int mode;
    test_seed(3);
    for (i = 0; i < 4 * n; ++i) u[i] = test_range(0.0, 3.0);
    for (i = 0; i < W; ++i)
        for (j = 0; j < W; ++j) {
            if (i + 1 < W) { en[2 * e] = (psimp_index)(i * W + j); en[2 * e + 1] = (psimp_index)((i + 1) * W + j); e++; }
            if (j + 1 < W) { en[2 * e] = (psimp_index)(i * W + j); en[2 * e + 1] = (psimp_index)(i * W + j + 1); e++; }
        }
    memset(&pr, 0, sizeof pr);
    pr.node_count = n; pr.label_count = 4; pr.edge_count = e;
    pr.unary_dense = u; pr.edge_nodes = en;
    for (mode = 0; mode < 2; ++mode) {
        psimp_graphcut_stats st;
        go = psimp_graphcut_options_default();
        memset(&L, 0, sizeof L);
        L.cancel = "*";
        if (mode) { go.progress = stage_cb; go.progress_user = &L; } else go.time_budget = TINY_BUDGET;
        for (i = 0; i < n; ++i) lab[i] = PSIMP_NONE;
        CHECK(psimp_graphcut_expand_stats(&pr, &go, lab, &eb, &ea, &st) == (mode ? PSIMP_ERR_CANCELLED : PSIMP_ERR_LIMIT));
        for (i = 0; i < n; ++i) if (lab[i] != PSIMP_NONE) break;
        CHECK(i == n && eb == 0 && ea == 0 && st.cycles == 0);
    }
    go = psimp_graphcut_options_default();
    CHECK(psimp_graphcut_expand(&pr, &go, lab, &eb, &ea) == PSIMP_OK && ea <= eb);
    free(u); free(en); free(lab);
}

/* The pipeline's budget, each stage's budget inside it, and a cancel at every stage. */
static void test_reconstruct_budgets(void)
{
    static const char *const stages[9] = {"classes", "ground", "normals", "planes", "segments", "kinetic",
                                          "simplify", "graphcut", "lift"};
    synth_city_options so;
    synth_city s;
    psimp_pointcloud c;
    int roles, k;
    CHECK(synth_city_scene_options(SYNTH_SCENE_HOUSE_TREE, 8, &so) == 0);
    so.size_x = so.size_y = 30.0;
    so.density = 4.0;
    CHECK(synth_city_make(&so, &s) == 0);
    c = synth_city_cloud(&s);
    c.labels = NULL;
    c.classification = NULL;
    for (roles = 0; roles < 2; ++roles) {
        psimp_reconstruct_options o = psimp_reconstruct_options_default();
        psimp_reconstruct_report rep;
        psimp_mesh m;
        stage_log L;
        psimp_result r;
        o.no_roles = !roles;
        memset(&L, 0, sizeof L);
        o.progress = stage_cb;
        o.progress_user = &L;
        CHECK(psimp_reconstruct(&c, &o, &m, &rep) == PSIMP_OK);
        for (k = roles ? 0 : 2; k < 9; ++k) CHECKM(seen(&L, stages[k]), "roles %d: stage %s not reported", roles, stages[k]);
        { /* a budget that is not spent changes nothing */
            psimp_reconstruct_options ob = psimp_reconstruct_options_default();
            psimp_mesh mb;
            ob.no_roles = !roles;
            ob.time_budget = ob.planes.time_budget = ob.kinetic.time_budget = 1e6;
            ob.simplify.time_budget = ob.lift.time_budget = 1e6;
            CHECK(psimp_reconstruct(&c, &ob, &mb, NULL) == PSIMP_OK);
            CHECK(mb.vertex_count == m.vertex_count && mb.face_count == m.face_count);
            if (mb.vertex_count == m.vertex_count && m.vertex_count)
                CHECK(memcmp(mb.positions, m.positions, 3 * m.vertex_count * sizeof(double)) == 0);
            psimp_mesh_free(&mb);
        }
        psimp_mesh_free(&m);
        /* the whole run's budget */
        o = psimp_reconstruct_options_default();
        o.no_roles = !roles;
        o.time_budget = TINY_BUDGET;
        r = psimp_reconstruct(&c, &o, &m, &rep);
        CHECKM(r == PSIMP_ERR_LIMIT, "roles %d: %s", roles, psimp_result_string(r));
        CHECK(mesh_zeroed(&m) && rep.failed_stage != NULL && strstr(rep.diag.message, "time budget") != NULL);
        printf("  roles %d, budget: %s at %s (%s)\n", roles, psimp_result_string(r), rep.failed_stage ? rep.failed_stage : "?", rep.diag.message);
        psimp_mesh_free(&m);
        /* a stage's own budget */
        for (k = 0; k < 4; ++k) {
            static const char *const names[4] = {"planes", "kinetic", "simplify", "lift"};
            o = psimp_reconstruct_options_default();
            o.no_roles = !roles;
            if (k == 0) o.planes.time_budget = TINY_BUDGET;
            if (k == 1) o.kinetic.time_budget = TINY_BUDGET;
            if (k == 2) o.simplify.time_budget = TINY_BUDGET;
            if (k == 3) o.lift.time_budget = TINY_BUDGET;
            r = psimp_reconstruct(&c, &o, &m, &rep);
            CHECKM(r == PSIMP_ERR_LIMIT && rep.failed_stage && strcmp(rep.failed_stage, names[k]) == 0,
                   "roles %d, budget of %s: %s at %s", roles, names[k], psimp_result_string(r), rep.failed_stage ? rep.failed_stage : "?");
            CHECK(mesh_zeroed(&m));
            psimp_mesh_free(&m);
        }
        /* a cancel at each stage */
        for (k = roles ? 0 : 2; k < 9; ++k) {
            o = psimp_reconstruct_options_default();
            o.no_roles = !roles;
            memset(&L, 0, sizeof L);
            L.cancel = stages[k];
            o.progress = stage_cb;
            o.progress_user = &L;
            r = psimp_reconstruct(&c, &o, &m, &rep);
            CHECKM(r == PSIMP_ERR_CANCELLED, "roles %d, cancel at %s: %s", roles, stages[k], psimp_result_string(r));
            CHECK(mesh_zeroed(&m) && rep.failed_stage != NULL);
            psimp_mesh_free(&m);
        }
    }
    synth_city_free(&s);
}

int main(void)
{
    RUN(test_endless_options);
    RUN(test_stage_budgets);
    RUN(test_graphcut_budget);
    RUN(test_reconstruct_budgets);
    RUN(test_graphcut_weights);
    RUN(test_las_lying_count);
    RUN(test_identical_single_empty);
    RUN(test_tiny_segments);
    RUN(test_one_plane);
    RUN(test_far_coordinates);
    RUN(test_million_collinear);
    return TEST_END();
}
