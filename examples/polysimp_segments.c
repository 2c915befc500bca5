/* polysimp segments: 2D line segments from a point cloud (planes, intersections, facades,
 * outlines), in the text format that `polysimp partition` reads.
 *
 *   polysimp segments IN.ply|obj|xyz|las|laz -o OUT.txt [--svg OUT.svg] [--footprints FP.txt]
 *            [--support F] [--gap F] [--min-segment F] [--segment-cell F] [--no-outlines]
 *            [plane options of `polysimp planes`] [--stats] [--quiet]
 * (--cell is the old spelling of --segment-cell here; the names: examples/polysimp_options.c)
 *
 * OUT.txt: one segment `x0 y0 x1 y1` per line (world coordinates). OUT.svg: the segments seen
 * from above, coloured by provenance (intersection red, facade blue, outline green, footprint
 * black). --stats prints the planes line, then
 *   polysimp stage=segments segments=N ms=F intersection=N facade=N boundary=N footprint=N */
#include "polysimp_cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int psimp_cli_plane_option(const char *o, const char *v, psimp_plane_options *po, psimp_read_options *ro, int *used);
int psimp_cli_load_and_detect(const char *what, const char *in, const psimp_read_options *ro,
                              psimp_plane_options *po, int stats, int quiet, psimp_pointcloud *cloud,
                              psimp_planes *planes);

static void cli_segments_usage(FILE *f)
{
    fprintf(f, "usage: polysimp segments IN.ply|obj|xyz|las|laz -o OUT.txt [--svg OUT.svg] [options]\n"
               "  --footprints FP.txt  footprint segments (x0 y0 x1 y1 lines) to append\n");
    cli_usage_segments(f);
    cli_usage_planes(f);
    fprintf(f, " input:     --drop-class C (LAS: drop points of classification C; repeatable)\n"
               " output:    --stats (figures on stdout)  --quiet (no progress on stderr)\n");
}

/* The segments seen from above (y up), coloured by provenance. Returns 0 or -1. */
static int cli_write_svg(const char *path, const psimp_segment_set *s)
{
    static const char *colour[4] = {"#d62728", "#1f77b4", "#2ca02c", "#000000"};
    double x0 = 0, y0 = 0, x1 = 1, y1 = 1, w, h, sw;
    size_t i;
    FILE *f = fopen(path, "w");
    if (!f) return -1;
    for (i = 0; i < s->count; ++i) {
        const psimp_segment2 *g = &s->segments[i];
        if (i == 0) { x0 = x1 = g->x0; y0 = y1 = g->y0; }
        x0 = g->x0 < x0 ? g->x0 : x0; x0 = g->x1 < x0 ? g->x1 : x0;
        x1 = g->x0 > x1 ? g->x0 : x1; x1 = g->x1 > x1 ? g->x1 : x1;
        y0 = g->y0 < y0 ? g->y0 : y0; y0 = g->y1 < y0 ? g->y1 : y0;
        y1 = g->y0 > y1 ? g->y0 : y1; y1 = g->y1 > y1 ? g->y1 : y1;
    }
    w = x1 - x0; h = y1 - y0;
    if (w <= 0) w = 1;
    if (h <= 0) h = 1;
    sw = (w > h ? w : h) / 800.0;
    fprintf(f, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" viewBox=\"%.3f %.3f %.3f %.3f\">\n",
            w >= h ? 1000 : (int)(1000 * w / h), h > w ? 1000 : (int)(1000 * h / w),
            -0.02 * w, -0.02 * h, 1.04 * w, 1.04 * h);
    fprintf(f, "<rect x=\"%.3f\" y=\"%.3f\" width=\"%.3f\" height=\"%.3f\" fill=\"white\"/>\n", -0.02 * w, -0.02 * h, 1.04 * w, 1.04 * h);
    /* local coordinates (x - x0, y1 - y): UTM values would lose precision in a viewer */
    for (i = 0; i < s->count; ++i) {
        const psimp_segment2 *g = &s->segments[i];
        int p = s->provenance[i] >= 0 && s->provenance[i] <= 3 ? s->provenance[i] : 3;
        fprintf(f, "<line x1=\"%.3f\" y1=\"%.3f\" x2=\"%.3f\" y2=\"%.3f\" stroke=\"%s\" stroke-width=\"%.3f\" stroke-opacity=\"%.2f\"/>\n",
                g->x0 - x0, y1 - g->y0, g->x1 - x0, y1 - g->y1, colour[p], 2.0 * sw, 0.4 + 0.6 * s->facade_likelihood[i]);
    }
    fprintf(f, "</svg>\n");
    return fclose(f) == 0 ? 0 : -1;
}

typedef struct cli_segments_args {
    const char *in, *out, *svg, *footprints;
    cli_common c;            /* --stats, --quiet */
    psimp_plane_options po;
    psimp_read_options ro;
    psimp_segment_options so;
} cli_segments_args;

/* Returns 1 when parsed, 0 after --help (exit 0), -1 on error. */
static int cli_segments_parse(int argc, char **argv, cli_segments_args *a)
{
    int i;
    for (i = 1; i < argc; ++i) {
        const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int used = 0, got;
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) { cli_segments_usage(stdout); return 0; }
        if (!strcmp(o, "-o") || !strcmp(o, "--svg") || !strcmp(o, "--footprints")) {
            if (!v) { fprintf(stderr, "polysimp segments: %s needs a file name\n", o); return -1; }
            if (o[1] == 'o') a->out = v; else if (o[2] == 's') a->svg = v; else a->footprints = v;
            ++i;
            continue;
        }
        if (cli_option_common(o, &a->c)) continue;
        got = cli_option_segments(!strcmp(o, "--cell") ? "--segment-cell" : o, v, &a->so);
        if (got == CLI_OPT_BAD) return -1;
        if (got != CLI_OPT_NONE) { i += got == CLI_OPT_VALUE; continue; }
        got = psimp_cli_plane_option(o, v, &a->po, &a->ro, &used);
        if (got < 0) return -1;
        if (got > 0) { i += used; continue; }
        if (o[0] == '-' && o[1] != '\0') { fprintf(stderr, "polysimp segments: unknown option '%s'\n", o); cli_segments_usage(stderr); return -1; }
        if (a->in) { fprintf(stderr, "polysimp segments: more than one input ('%s')\n", o); return -1; }
        a->in = o;
    }
    if (!a->in || !a->out) { fprintf(stderr, "polysimp segments: need an input file and -o OUT.txt\n"); cli_segments_usage(stderr); return -1; }
    return 1;
}

int psimp_cli_segments(int argc, char **argv)
{
    cli_segments_args a;
    psimp_pointcloud cloud;
    psimp_planes planes;
    psimp_segment_set set;
    psimp_segment2 *fp = NULL;
    size_t fp_count = 0, i, nprov[4] = {0, 0, 0, 0};
    psimp_diag diag;
    psimp_result r;
    double t0;
    char msg[512];
    int rc, quiet_flag;
    memset(&a, 0, sizeof a);
    a.po = psimp_plane_options_default();
    a.ro = psimp_read_options_default();
    a.so = psimp_segment_options_default();
    rc = cli_segments_parse(argc, argv, &a);
    if (rc <= 0) return rc < 0 ? 1 : 0;
    memset(&diag, 0, sizeof diag);
    if (a.footprints && (r = psimp_segments_load_text(a.footprints, NULL, &fp, &fp_count, &diag)) != PSIMP_OK) {
        snprintf(msg, sizeof msg, "%s: %s%s%s", a.footprints, psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
        return cli_fail("segments", msg);
    }
    rc = psimp_cli_load_and_detect("segments", a.in, &a.ro, &a.po, a.c.stats, a.c.quiet, &cloud, &planes);
    if (rc) { psimp_segments_free_array(NULL, fp, fp_count); return rc; }
    quiet_flag = a.c.quiet;
    a.so.footprints = fp; a.so.footprint_count = fp_count;
    a.so.progress = cli_progress; a.so.progress_user = &quiet_flag;
    t0 = cli_now_ms();
    r = psimp_segments_extract(&cloud, &planes, &a.so, &set);
    psimp_planes_free(&planes);
    psimp_pointcloud_free(&cloud);
    psimp_segments_free_array(NULL, fp, fp_count);
    if (r != PSIMP_OK) {
        snprintf(msg, sizeof msg, "segment extraction: %s", psimp_result_string(r));
        return cli_fail("segments", msg);
    }
    for (i = 0; i < set.count; ++i) if (set.provenance[i] >= 0 && set.provenance[i] <= 3) nprov[set.provenance[i]]++;
    if (a.c.stats)
        printf("polysimp stage=segments segments=%zu ms=%.1f intersection=%zu facade=%zu boundary=%zu footprint=%zu peak_kb=%ld\n",
               set.count, cli_now_ms() - t0, nprov[0], nprov[1], nprov[2], nprov[3], cli_peak_kb());
    memset(&diag, 0, sizeof diag);
    r = psimp_segments_save_text(a.out, set.segments, set.count, &diag);
    if (r == PSIMP_OK && a.svg && cli_write_svg(a.svg, &set) != 0) {
        psimp_segment_set_free(&set);
        snprintf(msg, sizeof msg, "%s: cannot write", a.svg);
        return cli_fail("segments", msg);
    }
    psimp_segment_set_free(&set);
    if (r != PSIMP_OK) {
        snprintf(msg, sizeof msg, "%s: %s%s%s", a.out, psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
        return cli_fail("segments", msg);
    }
    return 0;
}
