/* tests/fuzz/fuzz_pipeline.c - libFuzzer target: the whole pipeline, structure-aware. The input
 * is read as a small scene and options rather than a file: a header byte picks the mode,
 * then
 *   mode 0: points (int16 triples on a 0.15 mm to 50 cm grid, some with LAS classes and returns)
 *           -> psimp_reconstruct with options from the bytes (roles or not, simplification or
 *           not, K, lambda1, lambda2, mu, epsilon_z, k), and sometimes a failing allocation;
 *   mode 1: 2D segments (int16 on a grid, or tiny ones) -> kinetic partition -> simplify;
 *   mode 2: a generated scene (examples/psimp_synth.h) from a seed in the bytes -> reconstruct.
 * Every call must return a result code; a result must pass its checker (psimp_partition_check,
 * psimp_mesh_check), an injected allocation failure must give PSIMP_ERR_OUT_OF_MEMORY, and no
 * block may stay allocated. A hang shows as a libFuzzer timeout. Build and run with
 * tests/fuzz/run.sh SECONDS pipeline. */
#include "fuzz_common.h"
#include "psimp_synth.h"

typedef struct fz { const uint8_t *p; size_t n, i; } fz;
static unsigned fz_u8(fz *f) { return f->i < f->n ? f->p[f->i++] : 0u; }
static int fz_i16(fz *f) { unsigned a = fz_u8(f), b = fz_u8(f); return (int)(int16_t)(uint16_t)(a | (b << 8)); }
static double fz_unit(fz *f) { return (double)fz_u8(f) / 255.0; }

static void check_mesh(const psimp_mesh *m)
{
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    psimp_mesh_check_report cr;
    if (psimp_mesh_check(m, &co, &cr) != PSIMP_OK) abort();
    if (!cr.valid) abort();
}

static void options_from(fz *f, psimp_reconstruct_options *o)
{
    unsigned flags = fz_u8(f);
    *o = psimp_reconstruct_options_default();
    o->no_roles = (int)(flags & 1u);
    o->no_simplify = (int)((flags >> 1) & 1u);
    o->kinetic.crossings = (int)((flags >> 2) & 3u);
    o->simplify.lambda1 = 2.0 * fz_unit(f);
    o->simplify.lambda2 = 50.0 * fz_unit(f);
    o->lift.mu = 0.1 + 2.0 * fz_unit(f);
    o->lift.epsilon_z = 0.1 + fz_unit(f);
    o->planes.k = (int)(fz_u8(f) % 20u);
    o->simplify.max_rounds = 1 + (int)(fz_u8(f) % 60u);
}

/* psimp_reconstruct, with allocation `fail` failing when fail >= 0. */
static void run_reconstruct(const psimp_pointcloud *c, const psimp_reconstruct_options *o, long fail)
{
    psimp_mesh m;
    psimp_reconstruct_report rep;
    psimp_result r;
    test_alloc_reset(fail);
    r = psimp_reconstruct(c, o, &m, &rep);
    if (test_fail_happened && r != PSIMP_ERR_OUT_OF_MEMORY) abort();
    test_alloc_reset(-1);
    if (r == PSIMP_OK) check_mesh(&m);
    else if (m.face_count || m.positions || !rep.failed_stage) abort();
    psimp_mesh_free(&m);
}

static void mode_points(fz *f)
{
    size_t n = 0, cap, i;
    double unit, *xyz;
    uint8_t *cls, *ret;
    psimp_pointcloud c;
    psimp_reconstruct_options o;
    unsigned h = fz_u8(f);
    long fail = -1;
    options_from(f, &o);
    unit = 0.02 + 0.48 * fz_unit(f);
    /* mostly scenes within about 130 m; wide sparse ones (up to 16 km) cost the ground filter
     * and the terrain their whole grid (2^20 cells) and are drawn one time in eight */
    if ((h & 0x38u) != 0x38u) unit /= 128.0;
    if (h & 1u) fail = (long)fz_u8(f) * 8 + (long)(fz_u8(f) & 7u);
    cap = (f->n - f->i) / 6;
    if (cap > 4000) cap = 4000;
    xyz = (double *)malloc((3 * cap + 3) * sizeof(double));
    cls = (uint8_t *)malloc(cap + 1);
    ret = (uint8_t *)malloc(cap + 1);
    if (!xyz || !cls || !ret) abort();
    for (i = 0; i < cap; ++i) {
        xyz[3 * n] = unit * fz_i16(f);
        xyz[3 * n + 1] = unit * fz_i16(f);
        xyz[3 * n + 2] = 0.25 * unit * fz_i16(f);
        cls[n] = (uint8_t)(xyz[3 * n + 2] < 0.5 ? 2 : 6);
        ret[n] = 0x11;
        n++;
    }
    memset(&c, 0, sizeof c);
    c.count = n;
    c.xyz = xyz;
    if (h & 2u) c.classification = cls;
    if (h & 4u) c.returns = ret;
    run_reconstruct(&c, &o, fail);
    free(xyz); free(cls); free(ret);
}

static void mode_segments(fz *f)
{
    psimp_segment2 s[96];
    size_t n = 0;
    psimp_partition p;
    psimp_kinetic_options ko = psimp_kinetic_options_default();
    psimp_simplify_options so = psimp_simplify_options_default();
    psimp_result r;
    unsigned h = fz_u8(f);
    double unit = (h & 1u) ? 1e-6 + fz_unit(f) : 0.01 * (1 + fz_u8(f));
    ko.crossings = (int)((h >> 1) & 3u);
    so.lambda1 = 2.0 * fz_unit(f);
    so.lambda2 = 50.0 * fz_unit(f);
    so.max_rounds = 1 + (int)(fz_u8(f) % 40u);
    while (n < 96 && f->n - f->i >= 8) {
        s[n].x0 = unit * fz_i16(f); s[n].y0 = unit * fz_i16(f);
        s[n].x1 = unit * fz_i16(f); s[n].y1 = unit * fz_i16(f);
        n++;
    }
    r = psimp_kinetic_partition(s, n, &ko, &p, NULL);
    if (r == PSIMP_OK) {
        if (psimp_partition_check(&p, 0.0, NULL) != PSIMP_OK) abort();
        r = psimp_simplify(&p, &so, NULL);
        if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_INTERNAL) abort();
        if (psimp_partition_check(&p, PSIMP_SIMPLIFY_TOLERANCE, NULL) != PSIMP_OK) abort();
    } else if (p.faces || p.face_count) abort();
    psimp_partition_free(&p);
}

static void mode_synth(fz *f)
{
    synth_options so = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_reconstruct_options o;
    unsigned h = fz_u8(f);
    options_from(f, &o);
    so.seed = (unsigned long long)fz_u8(f) | ((unsigned long long)fz_u8(f) << 8) | ((unsigned long long)fz_u8(f) << 16);
    so.building_count = 1 + (int)(h & 1u);
    so.density = 1.0 + 3.0 * fz_unit(f);
    so.wall_density = 0.5;
    so.sigma = 0.2 * fz_unit(f);
    so.outlier_fraction = 0.05 * fz_unit(f);
    so.hole_fraction = 0.2 * fz_unit(f);
    if (synth_make(&so, &s) != 0) return;
    c = synth_cloud(&s);
    c.labels = NULL;
    run_reconstruct(&c, &o, (h & 2u) ? (long)fz_u8(f) * 4 : -1);
    synth_free(&s);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz f;
    f.p = data; f.n = size; f.i = 0;
    switch (fz_u8(&f) % 3u) {
    case 0: mode_points(&f); break;
    case 1: mode_segments(&f); break;
    default: mode_synth(&f); break;
    }
    test_alloc_reset(-1);
    if (test_live_blocks != 0) abort(); /* every block freed, on success and on failure */
    return 0;
}
