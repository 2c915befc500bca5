/* polysimp partition: 2D segments in, a (simplified) kinetic partition out.
 *
 *   polysimp partition IN.txt -o OUT.svg|OUT.obj|OUT.txt [--crossings K] [--time-threshold F]
 *            [--box-margin F] [--no-simplify] [--lambda1 F] [--lambda2 F] [--epsilon F]
 *            [--alpha-max DEG] [--l-min F] [--svg-steps PREFIX] [--stats] [--quiet]
 * (the option names of every subcommand: examples/polysimp_options.c)
 *
 * IN.txt: one segment `x0 y0 x1 y1` per line, blank lines and # comments allowed. OUT.svg: a
 * picture with histograms; OUT.obj: one face per polygon at z = 0, counter-clockwise from
 * above, shared vertices, input coordinates; OUT.txt: one edge `x0 y0 x1 y1` per line. */
#include "polysimp_cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct cli_partition_args {
    const char *in, *out, *svg_steps;
    int stats, quiet, simplify;
    psimp_kinetic_options kin;
    psimp_simplify_options simp;
} cli_partition_args;

static void cli_partition_usage(FILE *f)
{
    fprintf(f, "usage: polysimp partition IN.txt -o OUT.svg|OUT.obj|OUT.txt [options]\n"
               "  --no-simplify         keep the kinetic partition as it is\n"
               "  --svg-steps PREFIX    one SVG per outer simplification round: PREFIX_NNN.svg\n");
    cli_usage_kinetic(f);
    cli_usage_simplify(f);
    fprintf(f, " output:    --stats (one line of figures per stage on stdout)  --quiet (no progress on stderr)\n");
}

static int cli_partition_parse(int argc, char **argv, cli_partition_args *a)
{
    int i;
    memset(a, 0, sizeof(*a));
    a->simplify = 1;
    a->kin = psimp_kinetic_options_default();
    a->simp = psimp_simplify_options_default();
    for (i = 1; i < argc; ++i) {
        const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int got = CLI_OPT_NONE;
        cli_common c = {0, 0, 0};
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) { cli_partition_usage(stdout); exit(0); }
        else if (!strcmp(o, "-o") || !strcmp(o, "--svg-steps")) {
            if (!v) { fprintf(stderr, "polysimp partition: %s needs a file name\n", o); return 0; }
            if (o[1] == 'o') a->out = v; else a->svg_steps = v;
            ++i;
            continue;
        }
        else if (!strcmp(o, "--no-simplify")) { a->simplify = 0; continue; }
        else if (cli_option_common(o, &c)) { a->stats |= c.stats; a->quiet |= c.quiet; continue; }
        if ((got = cli_option_kinetic(o, v, &a->kin)) == CLI_OPT_NONE) got = cli_option_simplify(o, v, &a->simp);
        if (got == CLI_OPT_BAD) return 0;
        if (got != CLI_OPT_NONE) { i += got == CLI_OPT_VALUE; continue; }
        if (o[0] == '-' && o[1] != '\0') { fprintf(stderr, "polysimp partition: unknown option '%s'\n", o); return 0; }
        if (!a->in) a->in = o;
        else { fprintf(stderr, "polysimp partition: more than one input ('%s')\n", o); return 0; }
    }
    if (!a->in || !a->out) {
        fprintf(stderr, "polysimp partition: need an input file and -o OUT\n");
        cli_partition_usage(stderr);
        return 0;
    }
    if (!cli_ends_with(a->out, ".svg") && !cli_ends_with(a->out, ".obj") && !cli_ends_with(a->out, ".txt")) {
        fprintf(stderr, "polysimp partition: output '%s' must end in .svg, .obj or .txt\n", a->out);
        return 0;
    }
    return 1;
}

static psimp_result cli_partition_write(const char *path, const psimp_partition *p, psimp_diag *diag)
{
    psimp_result r;
    if (cli_ends_with(path, ".svg")) {
        psimp_svg_options so = psimp_svg_options_default();
        so.draw_segments = 1;
        return psimp_svg_partition_save(path, p, &so);
    }
    if (cli_ends_with(path, ".obj")) {
        psimp_mesh m;
        if ((r = psimp_partition_to_mesh(p, 0.0, &m)) != PSIMP_OK) return r;
        r = psimp_mesh_save(path, &m, 0, diag);
        psimp_mesh_free(&m);
        return r;
    } else {
        psimp_segment2 *e = NULL;
        size_t n = 0;
        if ((r = psimp_partition_edges_world(p, &e, &n)) != PSIMP_OK) return r;
        r = psimp_segments_save_text(path, e, n, diag);
        psimp_partition_free_array(p, e, n * sizeof(*e));
        return r;
    }
}

typedef struct cli_partition_steps { const char *prefix; int quiet; int failed; } cli_partition_steps;

static int cli_partition_round(void *user, int iteration, double energy, size_t lines, size_t vertices,
                               size_t faces, const psimp_partition *p)
{
    cli_partition_steps *s = (cli_partition_steps *)user;
    if (!s->quiet)
        fprintf(stderr, "\rsimplify     round %d: energy %.6g, %lu lines, %lu vertices, %lu polygons   ",
                iteration, energy, (unsigned long)lines, (unsigned long)vertices, (unsigned long)faces);
    if (s->prefix) {
        char path[4096];
        psimp_svg_options so = psimp_svg_options_default();
        snprintf(path, sizeof path, "%s_%03d.svg", s->prefix, iteration);
        if (psimp_svg_partition_save(path, p, &so) != PSIMP_OK) s->failed = 1;
    }
    return 0;
}

int psimp_cli_partition(int argc, char **argv)
{
    cli_partition_args a;
    psimp_segment2 *segs = NULL;
    size_t n = 0;
    psimp_partition p;
    psimp_diag diag;
    psimp_result r;
    double t0, t1;
    int status = 1;
    memset(&p, 0, sizeof p);
    memset(&diag, 0, sizeof diag);
    if (!cli_partition_parse(argc, argv, &a)) return 1;
    a.kin.progress = cli_progress;
    a.kin.progress_user = &a.quiet;
    r = psimp_segments_load_text(a.in, NULL, &segs, &n, &diag);
    if (r != PSIMP_OK) {
        fprintf(stderr, "polysimp partition: %s: %s%s%s\n", a.in, psimp_result_string(r),
                diag.message[0] ? ": " : "", diag.message);
        return 1;
    }
    t0 = cli_now_ms();
    r = psimp_kinetic_partition(segs, n, &a.kin, &p, &diag);
    t1 = cli_now_ms();
    if (r != PSIMP_OK) {
        fprintf(stderr, "polysimp partition: kinetic partition failed: %s%s%s\n", psimp_result_string(r),
                diag.message[0] ? ": " : "", diag.message);
        goto done;
    }
    if (a.stats)
        printf("polysimp stage=kinetic segments=%lu lines=%lu vertices=%lu edges=%lu polygons=%lu ms=%.3f\n",
               (unsigned long)n, (unsigned long)p.line_count, (unsigned long)p.vertex_count,
               (unsigned long)psimp_partition_edge_count(&p), (unsigned long)p.face_count, t1 - t0);
    if (a.simplify) {
        psimp_simplify_stats st;
        cli_partition_steps steps;
        size_t lines_in = p.line_count, faces_in = p.face_count;
        steps.prefix = a.svg_steps;
        steps.quiet = a.quiet;
        steps.failed = 0;
        a.simp.callback = cli_partition_round;
        a.simp.callback_user = &steps;
        t0 = cli_now_ms();
        r = psimp_simplify(&p, &a.simp, &st);
        t1 = cli_now_ms();
        if (!a.quiet) fputc('\n', stderr);
        if (r != PSIMP_OK) {
            fprintf(stderr, "polysimp partition: simplification failed: %s\n", psimp_result_string(r));
            goto done;
        }
        if (steps.failed) fprintf(stderr, "polysimp partition: could not write some --svg-steps pictures\n");
        if (a.stats)
            printf("polysimp stage=simplify lines_in=%lu lines_out=%lu vertices_out=%lu polygons_in=%lu "
                   "polygons_out=%lu orthogonal_pairs=%lu iterations=%d ms=%.3f\n",
                   (unsigned long)lines_in, (unsigned long)p.line_count, (unsigned long)p.vertex_count,
                   (unsigned long)faces_in, (unsigned long)p.face_count,
                   (unsigned long)psimp_partition_count_orthogonal(&p, 1e-4), st.iterations, t1 - t0);
    }
    r = cli_partition_write(a.out, &p, &diag);
    if (r != PSIMP_OK) {
        fprintf(stderr, "polysimp partition: cannot write %s: %s%s%s\n", a.out, psimp_result_string(r),
                diag.message[0] ? ": " : "", diag.message);
        goto done;
    }
    status = 0;
done:
    psimp_partition_free(&p);
    psimp_segments_free_array(NULL, segs, n);
    return status;
}
