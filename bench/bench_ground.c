/* bench/bench_ground.c - the ground filter (psimp_ground_filter) against the files' own classes
 * and on generated scenes, with its time.
 *
 *   make build/bench/bench_ground && build/bench/bench_ground [DATA_DIR] [--cell F] [--slope F]
 *        [--max-window F] [--et F] [--es F] [--density F]
 *
 * DATA_DIR (default ../shared/data) holds ahn3_delft_2.las and autzen_trim.las; a missing file is
 * skipped. For each file: the share of every class labelled ground, the agreement with the file's
 * class 2 over all points and Cohen's kappa, and the agreement on the points of classes 2 and 6
 * only; the terrain model built from the filter's ground against the one from the file's class
 * 2. Then generated tiles (tests/terrain_scene.h) of about 130 k and 1 M points: accuracy
 * against their truth and the time (--density: points per m^2 of the first; the second only at
 * the default 3). Never asserts. */
#define _POSIX_C_SOURCE 200809L
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "bench_util.h"
#include "terrain_scene.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>


/* The terrain model from the filter's ground against the one from the file's class 2: node
 * height differences over the data area, and each model's RMS to its own ground points. */
static void terrain_compare(const psimp_pointcloud *c, const uint8_t *cls)
{
    uint8_t *g1 = (uint8_t *)malloc(c->count), *g2 = (uint8_t *)malloc(c->count);
    psimp_terrain t1, t2;
    size_t i, m = 0;
    double ss = 0.0, worst = 0.0, t0, ms;
    for (i = 0; i < c->count; ++i) { g1[i] = cls[i] == 2; g2[i] = c->classification[i] == 2; }
    t0 = bench_wall_ms();
    if (psimp_terrain_build(c->xyz, c->count, g1, 0.0, NULL, &t1) != PSIMP_OK) { free(g1); free(g2); return; }
    ms = bench_wall_ms() - t0;
    if (psimp_terrain_build(c->xyz, c->count, g2, t1.cell, NULL, &t2) == PSIMP_OK && t2.nx == t1.nx && t2.ny == t1.ny) {
        for (i = 0; i < t1.nx * t1.ny; ++i)
            if (t1.covered[i]) {
                double e = t1.z[i] - t2.z[i];
                ss += e * e; m++;
                if (fabs(e) > worst) worst = fabs(e);
            }
        printf("  terrain (cell %.2f m, %lu x %lu nodes, %.1f ms): RMS to its ground points %.3f m (from class 2: %.3f m); "
               "against the class-2 terrain over the data area: RMS %.3f m, worst %.2f m\n", t1.cell,
               (unsigned long)t1.nx, (unsigned long)t1.ny, ms, t1.rms, t2.rms, m ? sqrt(ss / (double)m) : 0.0, worst);
    }
    psimp_terrain_free(&t1);
    psimp_terrain_free(&t2);
    free(g1); free(g2);
}

static void run_file(const char *dir, const char *name, const psimp_ground_options *o)
{
    char path[1024];
    psimp_pointcloud c;
    psimp_diag d;
    uint8_t *cls;
    size_t i, n, per[256][2], a = 0, b = 0, agree = 0, both = 0, both_ok = 0, ng = 0;
    double t0, ms, po, pe, pa, pb;
    psimp_result r;
    snprintf(path, sizeof path, "%s/%s", dir, name);
    memset(&d, 0, sizeof d);
    if (psimp_pointcloud_load(path, NULL, &c, &d) != PSIMP_OK || !c.classification) {
        printf("%s: skipped (not readable here)\n", name);
        return;
    }
    n = c.count;
    cls = (uint8_t *)malloc(n ? n : 1);
    t0 = bench_wall_ms();
    r = psimp_ground_filter(&c, o, cls);
    ms = bench_wall_ms() - t0;
    if (r != PSIMP_OK) { printf("%s: %s\n", name, psimp_result_string(r)); free(cls); psimp_pointcloud_free(&c); return; }
    memset(per, 0, sizeof per);
    for (i = 0; i < n; ++i) {
        int fg = c.classification[i] == 2, mg = cls[i] == 2;
        per[c.classification[i]][0]++;
        per[c.classification[i]][1] += (size_t)mg;
        agree += fg == mg; a += (size_t)fg; b += (size_t)mg; ng += (size_t)mg;
        if (c.classification[i] == 2 || c.classification[i] == 6) { both++; both_ok += fg == mg; }
    }
    po = (double)agree / (double)n;
    pa = (double)a / (double)n; pb = (double)b / (double)n;
    pe = pa * pb + (1.0 - pa) * (1.0 - pb);
    printf("%s: %lu points, %lu labelled ground, %.1f ms\n", name, (unsigned long)n, (unsigned long)ng, ms);
    for (i = 0; i < 256; ++i)
        if (per[i][0]) printf("  class %3lu: %8lu points, %6.2f%% labelled ground\n", (unsigned long)i,
                              (unsigned long)per[i][0], 100.0 * (double)per[i][1] / (double)per[i][0]);
    printf("  agreement with class 2: %.2f%% of all points, kappa %.4f; on classes 2 and 6: %.2f%%\n",
           100.0 * po, (po - pe) / (1.0 - pe), both ? 100.0 * (double)both_ok / (double)both : 0.0);
    terrain_compare(&c, cls);
    free(cls);
    psimp_pointcloud_free(&c);
}

static void run_scene(double size, double density, const psimp_ground_options *o)
{
    terrain_scene s;
    psimp_pointcloud c;
    uint8_t *cls;
    size_t i, ok = 0;
    double t0, ms;
    psimp_result r;
    if (!terrain_scene_make(&s, size, density, 5)) { printf("scene: out of memory\n"); terrain_scene_free(&s); return; }
    memset(&c, 0, sizeof c);
    c.count = s.count; c.xyz = s.xyz;
    cls = (uint8_t *)malloc(s.count);
    t0 = bench_wall_ms();
    r = psimp_ground_filter(&c, o, cls);
    ms = bench_wall_ms() - t0;
    for (i = 0; i < s.count && r == PSIMP_OK; ++i) ok += cls[i] == s.truth[i];
    printf("generated %.0f x %.0f m tile: %lu points, %s, %.2f%% right, %.1f ms\n", size, size,
           (unsigned long)s.count, psimp_result_string(r), 100.0 * (double)ok / (double)s.count, ms);
    if (r == PSIMP_OK) {
        psimp_terrain t;
        double ss = 0.0;
        for (i = 0; i < s.count; ++i) cls[i] = cls[i] == 2;
        t0 = bench_wall_ms();
        if (psimp_terrain_build(s.xyz, s.count, cls, 0.0, NULL, &t) == PSIMP_OK) {
            ms = bench_wall_ms() - t0;
            for (i = 0; i < t.nx * t.ny; ++i) {
                double e = t.z[i] - terrain_scene_ground(t.x0 + (double)(i % t.nx) * t.cell, t.y0 + (double)(i / t.nx) * t.cell);
                ss += e * e;
            }
            printf("  terrain: %lu x %lu nodes of %.2f m in %.1f ms, RMS to its points %.3f m, to the true ground %.3f m\n",
                   (unsigned long)t.nx, (unsigned long)t.ny, t.cell, ms, t.rms, sqrt(ss / (double)(t.nx * t.ny)));
            psimp_terrain_free(&t);
        }
    }
    free(cls);
    terrain_scene_free(&s);
}

int main(int argc, char **argv)
{
    psimp_ground_options o = psimp_ground_options_default();
    const char *dir = "../shared/data";
    double density = 3.0;
    int i;
    for (i = 1; i < argc; ++i) {
        if (i + 1 < argc && strcmp(argv[i], "--cell") == 0) o.cell = atof(argv[++i]);
        else if (i + 1 < argc && strcmp(argv[i], "--slope") == 0) o.slope = atof(argv[++i]);
        else if (i + 1 < argc && strcmp(argv[i], "--max-window") == 0) o.max_window = atof(argv[++i]);
        else if (i + 1 < argc && strcmp(argv[i], "--et") == 0) o.elevation_threshold = atof(argv[++i]);
        else if (i + 1 < argc && strcmp(argv[i], "--es") == 0) o.elevation_scale = atof(argv[++i]);
        else if (i + 1 < argc && strcmp(argv[i], "--density") == 0) density = atof(argv[++i]);
        else dir = argv[i];
    }
    printf("bench_ground: cell %g, slope %g, max_window %g, et %g, es %g (0 = default)\n", o.cell, o.slope,
           o.max_window, o.elevation_threshold, o.elevation_scale);
    run_file(dir, "ahn3_delft_2.las", &o);
    run_file(dir, "autzen_trim.las", &o);
    if (getenv("BENCH_GROUND_FILES_ONLY")) return 0;
    run_scene(200.0, density, &o);
    if (density == 3.0) run_scene(580.0, 3.0, &o);
    return 0;
}
