/* bench/bench_graphcut.c - speed of the built-in max-flow and alpha-expansion (>>graphcut).
 * Target (issue 17): the 4-connected 200 x 200 grid with 8 labels and Potts weights at least 5x
 * faster than CGAL 5.5's alpha_expansion_graphcut (MaxFlow back end) at the same or lower energy.
 *
 * Generates grid-like graphs (a 4-connected grid plus random short "diagonal" edges) with random
 * unaries in [0, 10) and random Potts weights in [0, 3), solves them from each node's cheapest
 * label, and prints the median of several runs. Also sparse problems with 100 to 3000 labels and
 * a metric (|height difference| x weight) pairwise term, as the lift uses (with 100 labels the
 * networks are partial and kept between moves).
 * Target (issue 5): < 38 ms for 10,000 nodes / 30,000 edges / 8 labels (gco-v3: ~190 ms).
 *   cc -std=c99 -O2 -Ibuild/h_gc bench/bench_graphcut.c -o build/h_gc/bench_graphcut -lm
 *   ./build/h_gc/bench_graphcut [runs] [NAME]   (NAME: only the cases whose name contains it)
 *   ./build/h_gc/bench_graphcut --dump FILE     (writes the issue-17 grid in the text format of
 *                                                `polysimp graphcut`, to time it in a fresh process) */
#define _POSIX_C_SOURCE 200809L
#if defined(__linux__)
#define _DEFAULT_SOURCE /* madvise */
#include <sys/mman.h>
#endif
#if defined(__linux__) && defined(MADV_HUGEPAGE)
/* The library's hint for large blocks, as the `polysimp` program sets it: the expansion's block
 * of kept networks is then first touched in huge pages (the first_ms column). */
static void bench_advise(void *p, size_t bytes) { (void)madvise(p, bytes, MADV_HUGEPAGE); }
#define POLYSIMP_ADVISE_LARGE(ptr, bytes) bench_advise((ptr), (bytes))
#endif
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "bench_util.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

static unsigned long long rng = 88172645463325252ULL;
static double uni(void)
{
    rng ^= rng >> 12; rng ^= rng << 25; rng ^= rng >> 27;
    return (double)((rng * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1000.0 + (double)ts.tv_nsec / 1e6;
}


typedef struct bench_problem {
    psimp_graphcut_problem p;
    double *unary, *w, *h, *costs;
    psimp_index *en, *off, *labs;
} bench_problem;

/* side x side grid, 4-connected, plus random edges to a node 1..side+1 ahead until `edges`. */
static void make_grid(bench_problem *b, size_t side, size_t edges, size_t labels)
{
    size_t n = side * side, i, m = 0;
    memset(b, 0, sizeof(*b));
    b->unary = (double *)malloc(n * labels * sizeof(double));
    b->en = (psimp_index *)malloc(2 * edges * sizeof(psimp_index));
    b->w = (double *)malloc(edges * sizeof(double));
    for (i = 0; i < n * labels; ++i) b->unary[i] = 10.0 * uni();
    for (i = 0; i < n && m < edges; ++i) {
        if (i % side + 1 < side) { b->en[2 * m] = (psimp_index)i; b->en[2 * m + 1] = (psimp_index)(i + 1); b->w[m++] = 3.0 * uni(); }
        if (i + side < n && m < edges) { b->en[2 * m] = (psimp_index)i; b->en[2 * m + 1] = (psimp_index)(i + side); b->w[m++] = 3.0 * uni(); }
    }
    while (m < edges) {
        size_t u = (size_t)(uni() * (double)n), v = u + side + (uni() < 0.5 ? 1 : 0) - (uni() < 0.5 ? 2 : 0);
        if (v >= n || v == u) continue;
        b->en[2 * m] = (psimp_index)u; b->en[2 * m + 1] = (psimp_index)v; b->w[m++] = 3.0 * uni();
    }
    b->p.node_count = n;
    b->p.label_count = labels;
    b->p.edge_count = edges;
    b->p.unary_dense = b->unary;
    b->p.unary_missing = HUGE_VAL;
    b->p.edge_nodes = b->en;
    b->p.edge_weights = b->w;
}

static double height_pair(void *user, psimp_index e, psimp_index a, psimp_index b)
{
    const bench_problem *q = (const bench_problem *)user;
    return q->w[e] * fabs(q->h[a] - q->h[b]);
}

/* The grid of make_grid with sparse unaries: `per` candidate labels among `labels`, metric pairwise. */
static void make_sparse(bench_problem *b, size_t side, size_t edges, size_t labels, size_t per)
{
    size_t n, i, j;
    make_grid(b, side, edges, 1);
    n = b->p.node_count;
    b->off = (psimp_index *)malloc((n + 1) * sizeof(psimp_index));
    b->labs = (psimp_index *)malloc(n * per * sizeof(psimp_index));
    b->costs = (double *)malloc(n * per * sizeof(double));
    b->h = (double *)malloc(labels * sizeof(double));
    for (i = 0; i < labels; ++i) b->h[i] = 20.0 * uni();
    for (i = 0; i < n; ++i) {
        size_t region = (i % side) / 10 + (i / side) / 10 * 100; /* nearby nodes share candidates */
        b->off[i] = (psimp_index)(i * per);
        for (j = 0; j < per; ++j) {
            b->labs[i * per + j] = (psimp_index)((region * 7 + j * 13) % labels);
            b->costs[i * per + j] = 10.0 * uni();
        }
    }
    b->off[n] = (psimp_index)(n * per);
    b->p.unary_dense = NULL;
    b->p.label_count = labels;
    b->p.unary_offsets = b->off;
    b->p.unary_labels = b->labs;
    b->p.unary_costs = b->costs;
    b->p.pairwise = height_pair;
    b->p.pairwise_user = b;
}

/* Writes the problem in the text format of `polysimp graphcut` (%.17g: the doubles read back exactly). */
static int dump_problem(const bench_problem *b, const char *path)
{
    FILE *f = fopen(path, "w");
    size_t i, l, n = b->p.node_count, k = b->p.label_count;
    int ok;
    if (!f) { fprintf(stderr, "bench_graphcut: cannot write %s\n", path); return 0; }
    fprintf(f, "# bench_graphcut --dump: 200 x 200 4-connected grid, 8 labels, Potts (issue 17), rng 20261223\n");
    fprintf(f, "nodes %zu labels %zu edges %zu\n", n, k, b->p.edge_count);
    for (i = 0; i < n; ++i)
        for (l = 0; l < k; ++l) fprintf(f, "%.17g%c", b->unary[i * k + l], l + 1 < k ? ' ' : '\n');
    for (i = 0; i < b->p.edge_count; ++i)
        fprintf(f, "%u %u %.17g\n", (unsigned)b->en[2 * i], (unsigned)b->en[2 * i + 1], b->w[i]);
    ok = !ferror(f);
    ok = (fclose(f) == 0) && ok;
    if (!ok) fprintf(stderr, "bench_graphcut: error writing %s\n", path);
    return ok;
}

static void free_problem(bench_problem *b)
{
    free(b->unary); free(b->w); free(b->h); free(b->costs); free(b->en); free(b->off); free(b->labs);
}

/* CPU model, CPU count and load average: the figures mean little on a busy machine. */
static void print_machine(void)
{
    char line[256], model[128] = "unknown";
    int cpus = 0;
    FILE *f = fopen("/proc/cpuinfo", "r");
    if (f) {
        while (fgets(line, sizeof line, f)) {
            if (strncmp(line, "model name", 10) == 0 && strchr(line, ':')) {
                snprintf(model, sizeof model, "%s", strchr(line, ':') + 2);
                model[strcspn(model, "\n")] = '\0';
            }
            if (strncmp(line, "processor", 9) == 0) cpus++;
        }
        fclose(f);
    }
    line[0] = '\0';
    f = fopen("/proc/loadavg", "r");
    if (f) { if (!fgets(line, sizeof line, f)) line[0] = '\0'; fclose(f); }
    line[strcspn(line, "\n")] = '\0';
    printf("machine: %s, %d cpus, loadavg %s\n", model, cpus, line);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double cpu_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1000.0 + (double)ts.tv_nsec / 1e6;
}

static const char *only; /* argv[2]: run only the cases whose name contains it (profiling) */

static void run_opt(const char *name, const bench_problem *b, int runs, int reuse)
{
    psimp_index *lab = (psimp_index *)malloc(b->p.node_count * sizeof(psimp_index));
    double t[32], c[32], eb = 0.0, ea = 0.0, first = 0.0;
    psimp_graphcut_options o = psimp_graphcut_options_default();
    psimp_graphcut_stats st;
    psimp_result r = PSIMP_OK;
    int k;
    size_t i;
    memset(&st, 0, sizeof(st));
    if (only && !strstr(name, only)) { free(lab); return; }
    if (runs > 32) runs = 32;
    for (k = 0; k < runs; ++k) {
        double t0, c0;
        for (i = 0; i < b->p.node_count; ++i) lab[i] = PSIMP_NONE;
        o.reuse_networks = reuse;
        t0 = now_ms();
        c0 = cpu_ms();
        r = psimp_graphcut_expand_stats(&b->p, &o, lab, &eb, &ea, &st);
        c[k] = cpu_ms() - c0;
        t[k] = now_ms() - t0;
        if (k == 0) first = t[0];
    }
    qsort(t, (size_t)runs, sizeof(double), cmp_double);
    qsort(c, (size_t)runs, sizeof(double), cmp_double);
    printf("%-40s nodes=%zu labels=%zu edges=%zu reuse=%d  median_ms=%.2f min_ms=%.2f first_ms=%.2f cpu_median_ms=%.2f"
           "  energy_before=%.6f energy_after=%.6f  cycles=%d moves=%zu accepted=%zu  %s\n",
           name, b->p.node_count, b->p.label_count, b->p.edge_count, reuse, t[runs / 2], t[0], first, c[runs / 2], eb, ea,
           st.cycles, st.moves_tried, st.moves_accepted, psimp_result_string(r));
    fflush(stdout);
    free(lab);
}

static void run(const char *name, const bench_problem *b, int runs)
{
    run_opt(name, b, runs, 0);
}

int main(int argc, char **argv)
{
    int runs = argc > 1 ? atoi(argv[1]) : 7;
    bench_problem b;
    if (argc == 3 && !strcmp(argv[1], "--dump")) { /* the same instance as the last case below */
        int ok;
        rng = 20261223ULL;
        make_grid(&b, 200, 2 * 200 * 199, 8);
        ok = dump_problem(&b, argv[2]);
        free_problem(&b);
        return ok ? 0 : 1;
    }
    if (runs < 1) runs = 1;
    only = argc > 2 ? argv[2] : NULL;
#ifdef __GLIBC__
    /* Keep freed memory in the process between runs, as a long-lived program's heap would: on
     * this VM a first touch of a page costs ~20 us (the first_ms column shows the cold run). */
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
    printf("bench_graphcut: polysimp %s, %d runs each (median), CLOCK_MONOTONIC; command: %s %d\n",
           psimp_version_string(), runs, argv[0], runs);
    print_machine();
    make_grid(&b, 100, 30000, 8);
    run("grid 100x100 Potts", &b, runs);
    run_opt("grid 100x100 Potts (rebuild each move)", &b, runs, -1);
    free_problem(&b);
    make_grid(&b, 100, 30000, 32);
    run("grid 100x100 Potts 32 labels", &b, runs);
    free_problem(&b);
    make_grid(&b, 317, 300000, 8);
    run("grid 317x317 Potts", &b, runs);
    run_opt("grid 317x317 Potts (rebuild each move)", &b, runs, -1);
    free_problem(&b);
    make_sparse(&b, 100, 30000, 1000, 8);
    run("grid 100x100 sparse metric 1000L", &b, runs);
    free_problem(&b);
    make_sparse(&b, 317, 300000, 3000, 8);
    run("grid 317x317 sparse metric 3000L", &b, runs);
    free_problem(&b);
    make_sparse(&b, 100, 30000, 100, 8); /* last, so that the graphs above stay the same */
    run("grid 100x100 sparse metric 100L (kept)", &b, runs);
    free_problem(&b);
    rng = 20261223ULL; /* issue 17: 4-connected only (2 * 200 * 199 edges), Potts, 8 labels */
    make_grid(&b, 200, 2 * 200 * 199, 8);
    run("grid 200x200 4-connected Potts", &b, runs);
    run_opt("grid 200x200 4-connected Potts (rebuild each move)", &b, runs, -1);
    free_problem(&b);
    printf("peak_kb=%ld\n", peak_kb());
    return 0;
}
