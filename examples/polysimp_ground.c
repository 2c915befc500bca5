/* polysimp ground: ground / not-ground labels of a point cloud.
 *
 *   polysimp ground IN.ply|obj|xyz|las -o OUT.ply [--no-classes] [--cell F] [--slope F]
 *            [--max-window F] [--ascii] [--stats] [--quiet]
 *
 * OUT.ply: the input points in input order with a `uchar classification` property, 2 = ground,
 * 1 = not ground. When the file has classes and class 2 among them, those are used (class 2 ->
 * 2, any other -> 1); with --no-classes, or without them, the ground filter (SMRF) runs.
 * --stats prints
 *   polysimp stage=ground points=N ground=N ms=F */
#include "polysimp_cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void cli_ground_usage(FILE *f)
{
    fprintf(f,
            "usage: polysimp ground IN.ply|obj|xyz|las -o OUT.ply [options]\n"
            "  --no-classes     run the ground filter even when the file has a class 2\n"
            "  --cell F         metres: grid cell of the filter (1, coarser for sparse points)\n"
            "  --slope F        rise over run of the terrain kept (0.15)\n"
            "  --max-window F   metres: largest window, half the widest building removed (20)\n"
            "  --ascii          ASCII PLY output\n"
            "  --stats          figures on stdout\n"
            "  --quiet          no progress on stderr\n");
}

int psimp_cli_ground(int argc, char **argv)
{
    const char *in = NULL, *out = NULL;
    int stats = 0, quiet = 0, ascii = 0, no_classes = 0, use_file = 0, i;
    psimp_ground_options go = psimp_ground_options_default();
    psimp_pointcloud cloud, view;
    psimp_diag diag;
    psimp_result r;
    uint8_t *cls;
    size_t k, ground = 0;
    double t0, ms;
    char msg[512];
    for (i = 1; i < argc; ++i) {
        const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        double dv = 0.0;
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) { cli_ground_usage(stdout); return 0; }
        if (!strcmp(o, "-o")) { if (!v) return cli_fail("ground", "-o needs a file name"); out = v; ++i; continue; }
        if (!strcmp(o, "--stats")) { stats = 1; continue; }
        if (!strcmp(o, "--quiet")) { quiet = 1; continue; }
        if (!strcmp(o, "--ascii")) { ascii = 1; continue; }
        if (!strcmp(o, "--no-classes")) { no_classes = 1; continue; }
        if (!strcmp(o, "--cell") || !strcmp(o, "--slope") || !strcmp(o, "--max-window")) {
            if (!cli_parse_double(o, v, &dv)) return 1;
            if (!(dv > 0.0)) { fprintf(stderr, "polysimp ground: %s must be positive\n", o); return 1; }
            if (!strcmp(o, "--cell")) go.cell = dv;
            else if (!strcmp(o, "--slope")) go.slope = dv;
            else go.max_window = dv;
            ++i;
            continue;
        }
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
    if (diag.skipped && !quiet) fprintf(stderr, "polysimp ground: %s: %zu points skipped (%s)\n", in, diag.skipped, diag.message);
    if (cloud.count == 0) { psimp_pointcloud_free(&cloud); return cli_fail("ground", "the input has no points"); }
    cls = (uint8_t *)malloc(cloud.count);
    if (!cls) { psimp_pointcloud_free(&cloud); return cli_fail("ground", "out of memory"); }
    if (!no_classes && cloud.classification)
        for (k = 0; k < cloud.count && !use_file; ++k) use_file = cloud.classification[k] == 2;
    go.progress = cli_progress;
    go.progress_user = &quiet;
    t0 = cli_now_ms();
    if (use_file) {
        for (k = 0; k < cloud.count; ++k) cls[k] = cloud.classification[k] == 2 ? 2 : 1;
        r = PSIMP_OK;
    } else r = psimp_ground_filter(&cloud, &go, cls);
    ms = cli_now_ms() - t0;
    if (r != PSIMP_OK) {
        free(cls);
        psimp_pointcloud_free(&cloud);
        snprintf(msg, sizeof msg, "ground filter: %s", psimp_result_string(r));
        return cli_fail("ground", msg);
    }
    for (k = 0; k < cloud.count; ++k) ground += cls[k] == 2;
    if (stats) printf("polysimp stage=ground points=%zu ground=%zu ms=%.1f\n", cloud.count, ground, ms);
    view = cloud;
    view.normals = NULL;
    view.labels = NULL;
    view.classification = cls;
    memset(&diag, 0, sizeof diag);
    r = psimp_pointcloud_save_ply(out, &view, NULL, ascii, &diag);
    free(cls);
    psimp_pointcloud_free(&cloud);
    if (r != PSIMP_OK) {
        snprintf(msg, sizeof msg, "%s: %s%s%s", out, psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
        return cli_fail("ground", msg);
    }
    return 0;
}
