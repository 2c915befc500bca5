/* make_scene - writes a generated scene of several buildings as a PLY point cloud (for `make demo`
 * and the benches): flat, gabled, hipped and shed roofs on rectangular, L and U footprints, with
 * airborne-like sampling, noise, outliers and holes (examples/psimp_synth.h).
 *
 *   make_scene OUT.ply [--seed N] [--buildings N] [--density F] [--sigma F] [--utm]
 *
 * --density: roof and ground points per m^2 (10); --sigma: noise in metres (0.05); --utm: add
 * 548875, 4176972 to x, y (UTM-sized coordinates). Build:
 *   cc -std=c99 -O2 -Iexamples examples/make_scene.c -o make_scene -lm */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_diag diag;
    psimp_result r;
    const char *out = NULL;
    int i;
    o.building_count = 6;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--seed") && v) { o.seed = strtoull(v, NULL, 10); ++i; }
        else if (!strcmp(a, "--buildings") && v) { o.building_count = atoi(v); ++i; }
        else if (!strcmp(a, "--density") && v) { o.density = atof(v); ++i; }
        else if (!strcmp(a, "--sigma") && v) { o.sigma = atof(v); ++i; }
        else if (!strcmp(a, "--utm")) { o.offset_x = 548875.0; o.offset_y = 4176972.0; }
        else if (a[0] != '-' && !out) out = a;
        else { fprintf(stderr, "usage: make_scene OUT.ply [--seed N] [--buildings N] [--density F] [--sigma F] [--utm]\n"); return 1; }
    }
    if (!out || o.building_count < 1 || o.building_count > 100000 || !(o.density > 0) || !(o.sigma >= 0)) {
        fprintf(stderr, "usage: make_scene OUT.ply [--seed N] [--buildings N] [--density F] [--sigma F] [--utm]\n");
        return 1;
    }
    if (synth_make(&o, &s) != 0) { fprintf(stderr, "make_scene: out of memory\n"); return 1; }
    c = synth_cloud(&s);
    c.labels = NULL; /* the ground truth stays out of the file */
    memset(&diag, 0, sizeof diag);
    r = psimp_pointcloud_save_ply(out, &c, NULL, 0, &diag);
    if (r != PSIMP_OK) {
        fprintf(stderr, "make_scene: %s: %s\n", out, psimp_result_string(r));
        synth_free(&s);
        return 1;
    }
    printf("make_scene: %s: %zu points, %zu buildings, %zu roof facets, seed %llu\n", out, s.point_count,
           s.building_count, s.facet_count, (unsigned long long)o.seed);
    synth_free(&s);
    return 0;
}
