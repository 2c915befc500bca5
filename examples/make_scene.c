/* make_scene - writes a generated scene (examples/psimp_synth.h) as a point cloud, for `make demo`,
 * the benches and pictures.
 *
 * Building scenes (PLY only): flat, gabled, hipped and shed roofs on rectangular, L and U
 * footprints, with airborne-like sampling, noise, outliers and holes:
 *   make_scene OUT.ply [--seed N] [--buildings N] [--density F] [--sigma F] [--utm]
 * Realistic airborne scenes (synth_city_*: terrain relief, row houses, trees with several returns,
 * hedges, cars, a canal without points, occlusion gaps, LAS classes with errors, no normals):
 *   make_scene OUT.las|OUT.ply --scene NAME [--seed N] [--buildings N] [--density F] [--sigma F]
 *              [--class-error F] [--true-classes] [--truth FILE] [--utm] [--size X,Y] [--offset X,Y]
 *   NAME: terrain, tree, trees, house-tree, row-slope, town, tower, tower-cone, default; --buildings sets the number
 *   of detached houses (the rows of attached houses come on top).
 * --density: roof and ground points (building scenes) or pulses (realistic scenes) per m^2 (10 / 12);
 * --sigma: noise in metres (0.05); --class-error: fraction of misclassified points (0.03);
 * --true-classes: write the true classes instead; --truth: write the ground truth as text;
 * --utm: add 548875, 4176972 to x, y (UTM-sized coordinates). --size X,Y: the scene's extent in
 * metres, with its houses, rows, trees, hedges, cars and gaps scaled by the area (a city of the
 * town's make-up; the generator's time grows with points times objects, so a large city is
 * better made of several such blocks side by side, each moved by --offset X,Y metres). A .las output is LAS 1.2 point
 * format 1 with classes and returns; a .ply one has x y z and uchar classification. Build:
 *   cc -std=c99 -O2 -I. -Iexamples examples/make_scene.c -o make_scene -lm */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const scene_names[SYNTH_SCENE_COUNT] = {"terrain", "tree", "trees", "house-tree", "row-slope", "town", "tower",
                                                              "tower-cone"};

static void usage(void)
{
    fprintf(stderr, "usage: make_scene OUT.ply [--seed N] [--buildings N] [--density F] [--sigma F] [--utm]\n"
                    "       make_scene OUT.las|OUT.ply --scene terrain|tree|trees|house-tree|row-slope|town|tower|tower-cone|default\n"
                    "                  [--seed N] [--buildings N] [--density F] [--sigma F] [--class-error F]\n"
                    "                  [--true-classes] [--truth FILE] [--utm] [--size X,Y] [--offset X,Y]\n");
}

static int ends_with(const char *s, const char *ext)
{
    size_t n = strlen(s), m = strlen(ext), i;
    if (n < m) return 0;
    for (i = 0; i < m; ++i) {
        char c = s[n - m + i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (c != ext[i]) return 0;
    }
    return 1;
}

static int write_city(const char *out, const char *scene, unsigned long long seed, int houses, double density,
                      double sigma, double class_error, int true_classes, const char *truth, int utm,
                      const double size[2], const double offset[2])
{
    synth_city_options o;
    synth_city s;
    int kind = -1, k;
    for (k = 0; k < SYNTH_SCENE_COUNT; ++k) if (!strcmp(scene, scene_names[k])) kind = k;
    if (kind >= 0) synth_city_scene_options(kind, seed, &o);
    else if (!strcmp(scene, "default")) { o = synth_city_options_default(); o.seed = seed; }
    else { fprintf(stderr, "make_scene: unknown scene '%s'\n", scene); usage(); return 1; }
    if (houses >= 0) o.houses = houses;
    if (density > 0) o.density = density;
    if (sigma >= 0) o.sigma = sigma;
    if (class_error >= 0) o.class_error = class_error;
    if (utm) { o.offset_x = 548875.0; o.offset_y = 4176972.0; }
    o.offset_x += offset[0];
    o.offset_y += offset[1];
    if (size[0] > 0.0) {
        double k = size[0] * size[1] / (o.size_x * o.size_y);
        o.size_x = size[0]; o.size_y = size[1];
        o.houses = (int)(o.houses * k + 0.5); o.rows = (int)(o.rows * k + 0.5); o.trees = (int)(o.trees * k + 0.5);
        o.trees_touching = (int)(o.trees_touching * k + 0.5); o.hedges = (int)(o.hedges * k + 0.5);
        o.cars = (int)(o.cars * k + 0.5); o.occlusions = (int)(o.occlusions * k + 0.5);
    }
    if (synth_city_make(&o, &s) != 0) { fprintf(stderr, "make_scene: out of memory\n"); return 1; }
    if (ends_with(out, ".las")) {
        if (synth_city_save_las(&s, out, 0.001, true_classes) != 0) {
            fprintf(stderr, "make_scene: %s: cannot write\n", out);
            synth_city_free(&s);
            return 1;
        }
    } else {
        psimp_pointcloud c = synth_city_cloud(&s);
        psimp_diag diag;
        psimp_result r;
        c.labels = NULL; /* the ground truth stays out of the file */
        if (true_classes) c.classification = s.true_cls;
        memset(&diag, 0, sizeof diag);
        r = psimp_pointcloud_save_ply(out, &c, NULL, 0, &diag);
        if (r != PSIMP_OK) {
            fprintf(stderr, "make_scene: %s: %s\n", out, psimp_result_string(r));
            synth_city_free(&s);
            return 1;
        }
    }
    if (truth && synth_city_save_truth(&s, truth) != 0) {
        fprintf(stderr, "make_scene: %s: cannot write\n", truth);
        synth_city_free(&s);
        return 1;
    }
    printf("make_scene: %s: %zu points, %zu pulses, %zu buildings (%zu units, %zu planar regions), %zu trees, "
           "%zu hedges, %zu cars, canal %d, scene %s, seed %llu\n", out, s.point_count, s.pulse_count, s.building_count,
           s.unit_count, synth_city_planar_regions(&s), s.tree_count, s.hedge_count, s.car_count, s.canal, scene,
           (unsigned long long)seed);
    synth_city_free(&s);
    return 0;
}

int main(int argc, char **argv)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_diag diag;
    psimp_result r;
    const char *out = NULL, *scene = NULL, *truth = NULL;
    double class_error = -1.0, sigma = -1.0, density = -1.0;
    int i, true_classes = 0, utm = 0, buildings_given = 0;
    double size[2] = {0.0, 0.0}, offset[2] = {0.0, 0.0};
    o.building_count = 6;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--seed") && v) { o.seed = strtoull(v, NULL, 10); ++i; }
        else if (!strcmp(a, "--buildings") && v) { o.building_count = atoi(v); buildings_given = 1; ++i; }
        else if (!strcmp(a, "--density") && v) { density = atof(v); ++i; }
        else if (!strcmp(a, "--sigma") && v) { sigma = atof(v); ++i; }
        else if (!strcmp(a, "--scene") && v) { scene = v; ++i; }
        else if (!strcmp(a, "--class-error") && v) { class_error = atof(v); ++i; }
        else if (!strcmp(a, "--truth") && v) { truth = v; ++i; }
        else if (!strcmp(a, "--true-classes")) true_classes = 1;
        else if (!strcmp(a, "--utm")) utm = 1;
        else if (!strcmp(a, "--size") && v) {
            if (sscanf(v, "%lf,%lf", &size[0], &size[1]) != 2 || !(size[0] >= 10.0 && size[1] >= 10.0 &&
                                                                   size[0] <= 1e5 && size[1] <= 1e5)) { usage(); return 1; }
            ++i;
        }
        else if (!strcmp(a, "--offset") && v) {
            if (sscanf(v, "%lf,%lf", &offset[0], &offset[1]) != 2 || !(fabs(offset[0]) <= 1e7 && fabs(offset[1]) <= 1e7)) {
                usage();
                return 1;
            }
            ++i;
        }
        else if (a[0] != '-' && !out) out = a;
        else { usage(); return 1; }
    }
    if (!out || (density != -1.0 && !(density > 0)) || (sigma != -1.0 && !(sigma >= 0)) ||
        (class_error != -1.0 && !(class_error >= 0 && class_error <= 1))) { usage(); return 1; }
    if (scene) {
        if (buildings_given && (o.building_count < 0 || o.building_count > 10000)) { usage(); return 1; }
        return write_city(out, scene, o.seed, buildings_given ? o.building_count : -1, density, sigma, class_error,
                          true_classes, truth, utm, size, offset);
    }
    if (truth || true_classes || class_error != -1.0 || size[0] > 0.0 || offset[0] != 0.0 || offset[1] != 0.0 ||
        ends_with(out, ".las")) {
        fprintf(stderr, "make_scene: --truth, --class-error, --true-classes, --size, --offset and .las output need --scene\n");
        return 1;
    }
    if (density > 0) o.density = density;
    if (sigma >= 0) o.sigma = sigma;
    if (utm) { o.offset_x = 548875.0; o.offset_y = 4176972.0; }
    if (o.building_count < 1 || o.building_count > 100000) { usage(); return 1; }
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
