/* polysimp ground: ground / not-ground labels of a point cloud.
 *
 *   polysimp ground IN.ply|obj|xyz|las|laz -o OUT.ply [--no-classes] [--ground-cell F]
 *            [--slope F] [--max-window F] [--unit-metres F] [--ascii] [--stats] [--quiet]
 * (--cell is the old spelling of --ground-cell here; the names: examples/polysimp_options.c)
 *
 * OUT.ply: the input points in input order with a `uchar classification` property, 2 = ground,
 * 1 = not ground. When the file has classes and class 2 among them, those are used (class 2 ->
 * 2, any other -> 1); with --no-classes, or without them, the ground filter (SMRF) runs, in
 * metres (on a copy of a cloud whose LAS declares feet, or as --unit-metres says).
 * --stats prints
 *   polysimp stage=ground points=N ground=N ms=F */
#include "polysimp_cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void cli_ground_usage(FILE *f)
{
    fprintf(f, "usage: polysimp ground IN.ply|obj|xyz|las|laz -o OUT.ply [options]\n"
               "  --no-classes     run the ground filter even when the file has a class 2\n"
               "  --unit-metres F  metres per unit of the input's coordinates (default: its LAS units, else 1)\n");
    cli_usage_ground(f);
    fprintf(f, " output:    --ascii (ASCII PLY)  --stats (figures on stdout)  --quiet (no progress on stderr)\n");
}

int psimp_cli_ground(int argc, char **argv)
{
    const char *in = NULL, *out = NULL;
    int no_classes = 0, use_file = 0, i, got;
    cli_common common = {0, 0, 0};
    psimp_ground_options go = psimp_ground_options_default();
    psimp_pointcloud cloud, view;
    psimp_diag diag;
    psimp_result r;
    uint8_t *cls;
    size_t k, ground = 0;
    double t0, ms, unit_opt = 0.0, u[2];
    char msg[512];
    for (i = 1; i < argc; ++i) {
        const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) { cli_ground_usage(stdout); return 0; }
        if (!strcmp(o, "-o")) { if (!v) return cli_fail("ground", "-o needs a file name"); out = v; ++i; continue; }
        if (cli_option_common(o, &common)) continue;
        if (!strcmp(o, "--no-classes")) { no_classes = 1; continue; }
        if (!strcmp(o, "--unit-metres")) {
            if (!cli_parse_double(o, v, &unit_opt) || !(unit_opt > 0.0)) return cli_fail("ground", "--unit-metres needs a positive number");
            ++i;
            continue;
        }
        got = cli_option_ground(!strcmp(o, "--cell") ? "--ground-cell" : o, v, &go);
        if (got == CLI_OPT_BAD) return 1;
        if (got != CLI_OPT_NONE) { i += got == CLI_OPT_VALUE; continue; }
        if (o[0] == '-' && o[1] != '\0') { fprintf(stderr, "polysimp ground: unknown option '%s'\n", o); cli_ground_usage(stderr); return 1; }
        if (in) { fprintf(stderr, "polysimp ground: more than one input ('%s')\n", o); return 1; }
        in = o;
    }
    if (!in || !out) { fprintf(stderr, "polysimp ground: need an input file and -o OUT.ply\n"); cli_ground_usage(stderr); return 1; }
    if (!cli_ends_with(out, ".ply")) return cli_fail("ground", "the output must end in .ply");
    memset(&diag, 0, sizeof diag);
    r = psimp_pointcloud_load(in, NULL, &cloud, &diag);
    if (r != PSIMP_OK) {
        snprintf(msg, sizeof msg, "%s: %s%s%s", in, psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
        return cli_fail("ground", msg);
    }
    if (diag.skipped && !common.quiet) fprintf(stderr, "polysimp ground: %s: %zu points skipped (%s)\n", in, diag.skipped, diag.message);
    if (cloud.count == 0) { psimp_pointcloud_free(&cloud); return cli_fail("ground", "the input has no points"); }
    cls = (uint8_t *)malloc(cloud.count);
    if (!cls) { psimp_pointcloud_free(&cloud); return cli_fail("ground", "out of memory"); }
    if (!no_classes && cloud.classification)
        for (k = 0; k < cloud.count && !use_file; ++k) use_file = cloud.classification[k] == 2;
    go.progress = cli_progress;
    go.progress_user = &common.quiet;
    t0 = cli_now_ms();
    if (use_file) {
        for (k = 0; k < cloud.count; ++k) cls[k] = cloud.classification[k] == 2 ? 2 : 1;
        r = PSIMP_OK;
    } else {
        psimp_pointcloud metres = cloud; /* the filter's lengths are metres: a scaled copy, the output keeps the input */
        psimp_pointcloud_units(&cloud, unit_opt, u);
        metres.xyz = NULL;
        if (u[0] != 1.0 || u[1] != 1.0) {
            metres.xyz = (double *)malloc(cloud.count * 3 * sizeof(double));
            if (!metres.xyz) { free(cls); psimp_pointcloud_free(&cloud); return cli_fail("ground", "out of memory"); }
            memcpy(metres.xyz, cloud.xyz, cloud.count * 3 * sizeof(double));
            psimp_pointcloud_scale(&metres, u[0], u[1]);
        }
        r = psimp_ground_filter(metres.xyz ? &metres : &cloud, &go, cls);
        free(metres.xyz);
    }
    ms = cli_now_ms() - t0;
    if (r != PSIMP_OK) {
        free(cls);
        psimp_pointcloud_free(&cloud);
        snprintf(msg, sizeof msg, "ground filter: %s", psimp_result_string(r));
        return cli_fail("ground", msg);
    }
    for (k = 0; k < cloud.count; ++k) ground += cls[k] == 2;
    if (common.stats) printf("polysimp stage=ground points=%zu ground=%zu ms=%.1f\n", cloud.count, ground, ms);
    view = cloud;
    view.normals = NULL;
    view.labels = NULL;
    view.classification = cls;
    memset(&diag, 0, sizeof diag);
    r = psimp_pointcloud_save_ply(out, &view, NULL, common.ascii, &diag);
    free(cls);
    psimp_pointcloud_free(&cloud);
    if (r != PSIMP_OK) {
        snprintf(msg, sizeof msg, "%s: %s%s%s", out, psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
        return cli_fail("ground", msg);
    }
    return 0;
}
