/* polysimp planes: plane detection by region growing on a point cloud.
 *
 *   polysimp planes IN.ply|obj|xyz|las|laz -o OUT.ply [--k N] [--plane-distance F]
 *            [--plane-angle DEG] [--min-region N] [--spacing F] [--noise F] [--pca-normals]
 *            [--no-orient] [--drop-class C] [--ascii] [--stats] [--quiet]
 * (the option names of every subcommand: examples/polysimp_options.c)
 *
 * OUT.ply: the points coloured by plane (a fixed colour per label, grey for none) with the
 * plane index as the `label` property. --stats prints
 *   polysimp stage=planes points=N planes=N unassigned=N ms=F spacing=F noise=F threshold=F ...
 *   (then adjacent, peak_kb, facade_noise, facade_threshold) */
#include "polysimp_cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Shared with polysimp_segments.c: parses one plane-detection or reader option. Returns 1 when
 * `o` was one (then *used is the number of values taken), 0 when not, -1 on a bad value. */
int psimp_cli_plane_option(const char *o, const char *v, psimp_plane_options *po, psimp_read_options *ro, int *used);
/* Shared with polysimp_segments.c: loads IN, detects planes, prints the planes --stats line. */
int psimp_cli_load_and_detect(const char *what, const char *in, const psimp_read_options *ro,
                              psimp_plane_options *po, int stats, int quiet, psimp_pointcloud *cloud,
                              psimp_planes *planes);

int psimp_cli_plane_option(const char *o, const char *v, psimp_plane_options *po, psimp_read_options *ro, int *used)
{
    int r = cli_option_planes(o, v, po), c = 0;
    if (r == CLI_OPT_NONE && !strcmp(o, "--drop-class")) {
        if (!cli_parse_int(o, v, &c) || c > 255) { fprintf(stderr, "polysimp: %s takes a class from 0 to 255\n", o); return -1; }
        psimp_read_options_drop_las_class(ro, (unsigned)c);
        r = CLI_OPT_VALUE;
    }
    *used = r == CLI_OPT_VALUE;
    return r == CLI_OPT_BAD ? -1 : r != CLI_OPT_NONE;
}

int psimp_cli_load_and_detect(const char *what, const char *in, const psimp_read_options *ro,
                              psimp_plane_options *po, int stats, int quiet, psimp_pointcloud *cloud,
                              psimp_planes *planes)
{
    psimp_diag diag;
    psimp_result r;
    double t0;
    size_t i, unassigned = 0;
    static int quiet_flag;
    char msg[512];
    memset(&diag, 0, sizeof diag);
    r = psimp_pointcloud_load(in, ro, cloud, &diag);
    if (r != PSIMP_OK) {
        snprintf(msg, sizeof msg, "%s: %s%s%s", in, psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
        return cli_fail(what, msg);
    }
    if (diag.skipped && !quiet) fprintf(stderr, "polysimp %s: %s: %zu points skipped (%s)\n", what, in, diag.skipped, diag.message);
    quiet_flag = quiet;
    po->progress = cli_progress;
    po->progress_user = &quiet_flag;
    t0 = cli_now_ms();
    r = psimp_planes_detect(cloud, po, planes);
    if (r != PSIMP_OK) {
        psimp_pointcloud_free(cloud);
        snprintf(msg, sizeof msg, "plane detection: %s", psimp_result_string(r));
        return cli_fail(what, msg);
    }
    for (i = 0; i < planes->point_count; ++i) unassigned += planes->labels[i] < 0;
    if (stats)
        printf("polysimp stage=planes points=%zu planes=%zu unassigned=%zu ms=%.1f spacing=%.4f noise=%.4f "
               "threshold=%.4f adjacent=%zu peak_kb=%ld facade_noise=%.4f facade_threshold=%.4f\n",
               cloud->count, planes->plane_count, unassigned, cli_now_ms() - t0, planes->spacing, planes->noise,
               planes->distance_threshold, planes->adjacency_count, cli_peak_kb(), planes->facade_noise,
               planes->facade_distance_threshold);
    return 0;
}

static void cli_planes_usage(FILE *f)
{
    fprintf(f, "usage: polysimp planes IN.ply|obj|xyz|las|laz -o OUT.ply [options]\n");
    cli_usage_planes(f);
    fprintf(f, " input:     --drop-class C (LAS: drop points of classification C; repeatable)\n"
               " output:    --ascii (ASCII PLY)  --stats (figures on stdout)  --quiet (no progress on stderr)\n");
}

/* A fixed, well spread colour per label (golden-ratio hues); grey for -1. */
static void cli_label_colour(int32_t label, uint8_t *rgb)
{
    double h, s = 0.75, v = 0.95, f, p, q, t;
    int i;
    if (label < 0) { rgb[0] = rgb[1] = rgb[2] = 128; return; }
    h = (double)label * 0.6180339887498949;
    h = (h - (double)(long)h) * 6.0;
    i = (int)h; f = h - i;
    p = v * (1 - s); q = v * (1 - s * f); t = v * (1 - s * (1 - f));
    switch (i % 6) {
    case 0: rgb[0] = (uint8_t)(255 * v); rgb[1] = (uint8_t)(255 * t); rgb[2] = (uint8_t)(255 * p); break;
    case 1: rgb[0] = (uint8_t)(255 * q); rgb[1] = (uint8_t)(255 * v); rgb[2] = (uint8_t)(255 * p); break;
    case 2: rgb[0] = (uint8_t)(255 * p); rgb[1] = (uint8_t)(255 * v); rgb[2] = (uint8_t)(255 * t); break;
    case 3: rgb[0] = (uint8_t)(255 * p); rgb[1] = (uint8_t)(255 * q); rgb[2] = (uint8_t)(255 * v); break;
    case 4: rgb[0] = (uint8_t)(255 * t); rgb[1] = (uint8_t)(255 * p); rgb[2] = (uint8_t)(255 * v); break;
    default: rgb[0] = (uint8_t)(255 * v); rgb[1] = (uint8_t)(255 * p); rgb[2] = (uint8_t)(255 * q); break;
    }
}

int psimp_cli_planes(int argc, char **argv)
{
    const char *in = NULL, *out = NULL;
    int i, rc;
    cli_common common = {0, 0, 0};
    psimp_plane_options po = psimp_plane_options_default();
    psimp_read_options ro = psimp_read_options_default();
    psimp_pointcloud cloud, view;
    psimp_planes planes;
    psimp_diag diag;
    psimp_result r;
    uint8_t *rgb;
    size_t k;
    for (i = 1; i < argc; ++i) {
        const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int used = 0, got;
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) { cli_planes_usage(stdout); return 0; }
        if (!strcmp(o, "-o")) { if (!v) return cli_fail("planes", "-o needs a file name"); out = v; ++i; continue; }
        if (cli_option_common(o, &common)) continue;
        got = psimp_cli_plane_option(o, v, &po, &ro, &used);
        if (got < 0) return 1;
        if (got > 0) { i += used; continue; }
        if (o[0] == '-' && o[1] != '\0') { fprintf(stderr, "polysimp planes: unknown option '%s'\n", o); cli_planes_usage(stderr); return 1; }
        if (in) { fprintf(stderr, "polysimp planes: more than one input ('%s')\n", o); return 1; }
        in = o;
    }
    if (!in || !out) { fprintf(stderr, "polysimp planes: need an input file and -o OUT.ply\n"); cli_planes_usage(stderr); return 1; }
    if (!cli_ends_with(out, ".ply")) return cli_fail("planes", "the output must end in .ply");
    rc = psimp_cli_load_and_detect("planes", in, &ro, &po, common.stats, common.quiet, &cloud, &planes);
    if (rc) return rc;
    rgb = (uint8_t *)malloc(cloud.count ? 3 * cloud.count : 1);
    if (!rgb) { psimp_planes_free(&planes); psimp_pointcloud_free(&cloud); return cli_fail("planes", "out of memory"); }
    for (k = 0; k < cloud.count; ++k) cli_label_colour(planes.labels[k], rgb + 3 * k);
    view = cloud;
    view.labels = planes.labels;
    memset(&diag, 0, sizeof diag);
    r = psimp_pointcloud_save_ply(out, &view, rgb, common.ascii, &diag);
    free(rgb);
    psimp_planes_free(&planes);
    psimp_pointcloud_free(&cloud);
    if (r != PSIMP_OK) {
        char msg[512];
        snprintf(msg, sizeof msg, "%s: %s%s%s", out, psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
        return cli_fail("planes", msg);
    }
    return 0;
}
