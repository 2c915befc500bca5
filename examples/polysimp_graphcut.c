/* polysimp graphcut: alpha-expansion (>>graphcut) on a labelling problem in a text file.
 *
 *   polysimp graphcut IN.txt [-o OUT.txt] [--stats] [--quiet] [--max-cycles N] [--rebuild]
 * (progress on stderr when it is a terminal, as in every subcommand; --progress, the old flag
 * for it, is still accepted)
 *
 * IN.txt: '#' comment lines, then `nodes N labels K edges E`, N lines of K unary costs ("inf"
 * forbids a label), E lines `u v w` (0-based nodes, Potts weight w paid when the labels differ).
 * Starts from each node's cheapest label (ties to the lowest) and expands until no move lowers
 * the energy. -o writes one label per line (without -o and --stats the labels go to stdout).
 * --stats prints
 *   polysimp stage=graphcut nodes=N labels=N edges=N energy_before=F energy_after=F ms=F ...
 * where ms is the time of the expansion (parse_ms the time of reading the file). */
#include "polysimp_cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void gc_usage(FILE *f)
{
    fprintf(f, "usage: polysimp graphcut IN.txt [-o OUT.txt] [--stats] [--quiet] [--max-cycles N] [--rebuild]\n"
               "  -o OUT.txt        write the labels, one per line\n"
               "  --stats           print 'polysimp stage=graphcut ...' on stdout\n"
               "  --quiet           no progress on stderr\n"
               "  --max-cycles N    at most N cycles over the labels (0: the default, 100)\n"
               "  --rebuild         rebuild the max-flow network at every move (least memory)\n");
}

/* Reads a whole file; returns 0 and prints an error on failure. */
static int gc_read_file(const char *path, char **out, size_t *out_size)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL, *nb;
    size_t size = 0, cap = 0, got;
    *out = NULL;
    *out_size = 0;
    if (!f) { fprintf(stderr, "polysimp: graphcut: cannot open '%s'\n", path); return 0; }
    for (;;) {
        if (cap - size < 65536) {
            cap = cap ? cap * 2 : 1 << 20;
            nb = (char *)realloc(buf, cap);
            if (!nb) { free(buf); fclose(f); fprintf(stderr, "polysimp: graphcut: out of memory reading '%s'\n", path); return 0; }
            buf = nb;
        }
        got = fread(buf + size, 1, cap - size, f);
        size += got;
        if (got == 0) break;
    }
    if (ferror(f)) { free(buf); fclose(f); fprintf(stderr, "polysimp: graphcut: read error on '%s'\n", path); return 0; }
    fclose(f);
    *out = buf;
    *out_size = size;
    return 1;
}

static int gc_write_labels(const char *path, const psimp_index *labels, size_t n)
{
    FILE *f = path ? fopen(path, "w") : stdout;
    size_t i;
    int ok = 1;
    if (!f) { fprintf(stderr, "polysimp: graphcut: cannot write '%s'\n", path); return 0; }
    for (i = 0; i < n && ok; ++i) ok = fprintf(f, "%u\n", (unsigned)labels[i]) > 0;
    if (path) ok = (fclose(f) == 0) && ok;
    else ok = (fflush(f) == 0) && ok;
    if (!ok) fprintf(stderr, "polysimp: graphcut: error writing '%s'\n", path ? path : "stdout");
    return ok;
}

int psimp_cli_graphcut(int argc, char **argv)
{
    const char *in = NULL, *out = NULL;
    int i, status = 1;
    cli_common common = {0, 0, 0};
    char *text = NULL;
    size_t size = 0, k;
    psimp_graphcut_text prob;
    psimp_graphcut_options opt = psimp_graphcut_options_default();
    psimp_graphcut_stats st;
    psimp_diag diag;
    psimp_index *labels = NULL;
    psimp_result r;
    double t0, t1, t2, eb = 0.0, ea = 0.0;
    memset(&prob, 0, sizeof(prob));
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) { gc_usage(stdout); return 0; }
        else if (!strcmp(a, "-o")) {
            if (++i >= argc) return cli_fail("graphcut", "-o needs a file name");
            out = argv[i];
        } else if (cli_option_common(a, &common)) continue;
        else if (!strcmp(a, "--rebuild")) opt.reuse_networks = -1;
        else if (!strcmp(a, "--max-cycles")) {
            psimp_lift_options lo = psimp_lift_options_default(); /* the lift's --max-cycles: one name, one check */
            if (cli_option_lift(a, i + 1 < argc ? argv[i + 1] : NULL, &lo) != CLI_OPT_VALUE) return 1;
            opt.max_cycles = lo.max_cycles;
            ++i;
        } else if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr, "polysimp: graphcut: unknown option '%s'\n", a);
            gc_usage(stderr);
            return 1;
        } else if (!in) in = a;
        else return cli_fail("graphcut", "more than one input file");
    }
    if (!in) { gc_usage(stderr); return 1; }
    t0 = cli_now_ms();
    if (!gc_read_file(in, &text, &size)) return 1;
    r = psimp_graphcut_parse_text(text, size, NULL, &prob, &diag);
    free(text);
    if (r != PSIMP_OK) {
        if (r == PSIMP_ERR_PARSE || r == PSIMP_ERR_NONFINITE)
            fprintf(stderr, "polysimp: graphcut: %s:%lu: %s\n", in, (unsigned long)diag.line, diag.message);
        else
            fprintf(stderr, "polysimp: graphcut: %s: %s\n", in, psimp_result_string(r));
        return 1;
    }
    for (k = 0; k < prob.problem.node_count; ++k) { /* name the node the solver would refuse */
        size_t l, K = prob.problem.label_count;
        for (l = 0; l < K && !(prob.unary[k * K + l] <= 1.7976931348623157e308); ++l) {}
        if (l == K) {
            fprintf(stderr, "polysimp: graphcut: %s: node %lu has every label forbidden (inf)\n", in, (unsigned long)k);
            psimp_graphcut_text_free(&prob);
            return 1;
        }
    }
    labels = (psimp_index *)malloc((prob.problem.node_count ? prob.problem.node_count : 1) * sizeof(psimp_index));
    if (!labels) { psimp_graphcut_text_free(&prob); return cli_fail("graphcut", "out of memory"); }
    for (k = 0; k < prob.problem.node_count; ++k) labels[k] = PSIMP_NONE;
    opt.progress = cli_progress;
    opt.progress_user = &common.quiet;
    t1 = cli_now_ms();
    r = psimp_graphcut_expand_stats(&prob.problem, &opt, labels, &eb, &ea, &st);
    t2 = cli_now_ms();
    if (r != PSIMP_OK) {
        fprintf(stderr, "polysimp: graphcut: %s: %s\n", in, psimp_result_string(r));
        goto done;
    }
    if (common.stats)
        printf("polysimp stage=graphcut nodes=%lu labels=%lu edges=%lu energy_before=%.6f energy_after=%.6f ms=%.3f"
               " cycles=%d moves=%lu accepted=%lu converged=%d parse_ms=%.3f\n",
               (unsigned long)prob.problem.node_count, (unsigned long)prob.problem.label_count,
               (unsigned long)prob.problem.edge_count, eb, ea, t2 - t1, st.cycles, (unsigned long)st.moves_tried,
               (unsigned long)st.moves_accepted, st.converged, t1 - t0);
    if ((out || !common.stats) && !gc_write_labels(out, labels, prob.problem.node_count)) goto done;
    status = 0;
done:
    free(labels);
    psimp_graphcut_text_free(&prob);
    return status;
}
