/* bench/bench_pipeline.c - the whole pipeline on three generated scenes of the sizes of the
 * paper's table 1 (about 619,000 points / 213 segments; 1,000,000 / 813; 6,300,000 / 1681),
 * printed as that table: input points, line-segment extraction time (plane detection + segments),
 * segments, kinetic time, polygons, simplification time, polygons after, lift time, output
 * faces, whole pipeline time and peak memory.
 *
 *   bench_pipeline [--runs N] [--small]     (N runs per scene, the median is printed; default 1;
 *                                            --small: only the first two scenes)
 *
 * Then the same scenes through psimp_reconstruct, once with its defaults (point roles: the
 * ground filter and the terrain, the vegetation tests, the terrain-mode lift; the new stages of
 * issue 16, also timed alone) and once with no_roles (the stages above, the paper's setting):
 * the whole pipeline may not be more than 20% slower with the roles.
 *
 * Peak memory is the process's VmHWM after the scene (scenes run from small to large, so it is
 * the largest scene's peak so far, generator arrays included). Never asserts. */
#define _POSIX_C_SOURCE 199309L
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "bench_util.h"
#include "psimp_synth.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return 1000.0 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}


static void print_machine(void)
{
    char line[256], model[256] = "unknown CPU";
    int cpus = 0;
    FILE *f = fopen("/proc/cpuinfo", "r");
    if (f) {
        while (fgets(line, sizeof line, f)) {
            if (strncmp(line, "model name", 10) == 0 && cpus++ == 0) {
                char *c = strchr(line, ':');
                if (c) { strncpy(model, c + 2, sizeof model - 1); model[strcspn(model, "\n")] = '\0'; }
            }
        }
        fclose(f);
    }
    printf("machine: %s, %d logical CPUs (the pipeline uses one)\n", model, cpus);
}

typedef struct row {
    const char *name;
    int buildings;
    double density;
    unsigned long long seed;
    size_t points, segments, polygons, polygons_after, faces;
    double t_extract, t_kinetic, t_simplify, t_lift, t_total;
    double t_roles, t_rec_roles, t_rec_plain; /* psimp_point_roles_compute; psimp_reconstruct with / without roles */
    size_t faces_roles, buildings_roles;
    long peak;
    int ok;
} row;

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* One timed run of the stages; times in ms into t[5]. Returns 1 on success. */
static int run_once(const psimp_pointcloud *c, row *r, double t[5])
{
    psimp_planes planes;
    psimp_segment_set segs;
    psimp_partition part;
    psimp_mesh mesh;
    psimp_lift_report lr;
    psimp_simplify_stats st;
    double t0, t1;
    int ok = 0;
    memset(&planes, 0, sizeof planes); memset(&segs, 0, sizeof segs); memset(&part, 0, sizeof part);
    memset(&mesh, 0, sizeof mesh);
    t0 = now_ms();
    if (psimp_planes_detect(c, NULL, &planes) != PSIMP_OK) goto done;
    if (psimp_segments_extract(c, &planes, NULL, &segs) != PSIMP_OK) goto done;
    t1 = now_ms(); t[0] = t1 - t0; t0 = t1;
    {
        psimp_kinetic_options ko = psimp_kinetic_options_default();
        ko.box_margin = psimp_reconstruct_box_margin(c, &segs, 0.0);
        if (psimp_kinetic_partition(segs.segments, segs.count, &ko, &part, NULL) != PSIMP_OK) goto done;
    }
    t1 = now_ms(); t[1] = t1 - t0; t0 = t1;
    r->segments = segs.count;
    r->polygons = part.face_count;
    if (psimp_simplify(&part, NULL, &st) != PSIMP_OK) fprintf(stderr, "bench: simplify failed on %s\n", r->name);
    t1 = now_ms(); t[2] = t1 - t0; t0 = t1;
    r->polygons_after = part.face_count;
    if (psimp_lift_from_detection(c, &planes, &segs, &part, NULL, &mesh, &lr) != PSIMP_OK) goto done;
    t1 = now_ms(); t[3] = t1 - t0;
    r->faces = mesh.face_count;
    ok = 1;
done:
    psimp_mesh_free(&mesh);
    psimp_partition_free(&part);
    psimp_segment_set_free(&segs);
    psimp_planes_free(&planes);
    return ok;
}

/* psimp_reconstruct with its defaults or no_roles: ms, faces and buildings; 1 on success. */
static int run_reconstruct(const psimp_pointcloud *c, int no_roles, double *ms, size_t *faces, size_t *buildings)
{
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh m;
    double t0 = now_ms();
    o.no_roles = no_roles;
    if (psimp_reconstruct(c, &o, &m, &rep) != PSIMP_OK) return 0;
    *ms = now_ms() - t0;
    *faces = m.face_count;
    *buildings = rep.lift.buildings;
    psimp_mesh_free(&m);
    return 1;
}

static void run_row(row *r, int runs)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    double t[5][16];
    int k, i;
    o.seed = r->seed;
    o.building_count = r->buildings;
    o.density = r->density;
    if (synth_make(&o, &s) != 0) { fprintf(stderr, "bench: out of memory\n"); return; }
    c = synth_cloud(&s);
    c.labels = NULL;
    r->points = s.point_count;
    r->ok = 1;
    for (k = 0; k < runs && k < 16; ++k) {
        double tt[5], t0 = now_ms();
        if (!run_once(&c, r, tt)) { r->ok = 0; break; }
        tt[4] = now_ms() - t0;
        for (i = 0; i < 5; ++i) t[i][k] = tt[i];
    }
    if (r->ok) {
        for (i = 0; i < 5; ++i) qsort(t[i], (size_t)k, sizeof(double), cmp_double); /* doubles: ties harmless */
        r->t_extract = t[0][k / 2]; r->t_kinetic = t[1][k / 2]; r->t_simplify = t[2][k / 2];
        r->t_lift = t[3][k / 2]; r->t_total = t[4][k / 2];
    }
    if (r->ok) {
        psimp_point_roles roles;
        double t0 = now_ms();
        size_t faces, b;
        if (psimp_point_roles_compute(&c, NULL, &roles) == PSIMP_OK) {
            r->t_roles = now_ms() - t0;
            psimp_point_roles_free(&roles);
        }
        if (!run_reconstruct(&c, 0, &r->t_rec_roles, &r->faces_roles, &r->buildings_roles) ||
            !run_reconstruct(&c, 1, &r->t_rec_plain, &faces, &b))
            r->ok = 0;
    }
    r->peak = peak_kb();
    synth_free(&s);
}

int main(int argc, char **argv)
{
    row rows[3];
    int runs = 1, n = 3, i;
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--runs") && i + 1 < argc) runs = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--small")) n = 2;
    }
    if (runs < 1) runs = 1;
    if (runs > 16) runs = 16;
    memset(rows, 0, sizeof rows);
    rows[0].name = "BarnMVS-like";  rows[0].buildings = 6;  rows[0].density = 50.0; rows[0].seed = 101;
    rows[1].name = "Block-like";    rows[1].buildings = 24; rows[1].density = 19.2; rows[1].seed = 102;
    rows[2].name = "Dublin-like";   rows[2].buildings = 52; rows[2].density = 55.0; rows[2].seed = 103;
    printf("bench_pipeline: polysimp %s, generated scenes (examples/psimp_synth.h), median of %d run(s), "
           "single thread\n", psimp_version_string(), runs);
    printf("command: bench_pipeline%s --runs %d\n", n == 2 ? " --small" : "", runs);
    print_machine();
    for (i = 0; i < n; ++i) run_row(&rows[i], runs);
    printf("%-26s", "");
    for (i = 0; i < n; ++i) printf(" %14s", rows[i].name);
    printf("\n");
#define BENCH_ROW(label, fmt, field) do { printf("%-26s", label); \
    for (i = 0; i < n; ++i) { if (rows[i].ok) printf(" " fmt, rows[i].field); else printf(" %14s", "failed"); } printf("\n"); } while (0)
    BENCH_ROW("#input points", "%14zu", points);
    BENCH_ROW("Line-segment extraction ms", "%14.1f", t_extract);
    BENCH_ROW("#line-segments", "%14zu", segments);
    BENCH_ROW("Kinetic partitioning ms", "%14.1f", t_kinetic);
    BENCH_ROW("#polygons", "%14zu", polygons);
    BENCH_ROW("Simplification ms", "%14.1f", t_simplify);
    BENCH_ROW("#polygons after", "%14zu", polygons_after);
    BENCH_ROW("Lift optimization ms", "%14.1f", t_lift);
    BENCH_ROW("#output faces", "%14zu", faces);
    BENCH_ROW("Whole pipeline ms", "%14.1f", t_total);
    BENCH_ROW("Peak memory KiB (VmHWM)", "%14ld", peak);
    BENCH_ROW("Roles + terrain ms", "%14.1f", t_roles);
    BENCH_ROW("reconstruct ms, roles", "%14.1f", t_rec_roles);
    BENCH_ROW("reconstruct ms, no_roles", "%14.1f", t_rec_plain);
    BENCH_ROW("#faces, roles", "%14zu", faces_roles);
    BENCH_ROW("#buildings, roles", "%14zu", buildings_roles);
    printf("%-26s", "roles / no_roles");
    for (i = 0; i < n; ++i)
        if (rows[i].ok && rows[i].t_rec_plain > 0.0) printf(" %13.2fx", rows[i].t_rec_roles / rows[i].t_rec_plain);
        else printf(" %14s", "-");
    printf("\n");
#undef BENCH_ROW
    return 0;
}
