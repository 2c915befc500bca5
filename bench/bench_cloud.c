/* bench/bench_cloud.c - plane detection + segment extraction on generated airborne scenes of
 * about 1 million and 6.3 million points (the paper's BuildingBlock and Dublin sizes).
 *
 *   cc -std=c99 -O2 -I. -Iexamples bench/bench_cloud.c -o bench_cloud -lm && ./bench_cloud [RUNS]
 *
 * Prints the command, the input, the machine, the median wall time of RUNS runs (default 3) of
 * each stage, and the peak resident memory (VmHWM) per input point: of the whole process (the
 * generated scene included, 28 bytes a point) and of the library alone (the peak is reset with
 * /proc/self/clear_refs before the first run, when the kernel allows it). Never asserts. */
#define _POSIX_C_SOURCE 200809L
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double bench_now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

static double bench_cpu_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

static long bench_status_kb(const char *key)
{
    char line[256];
    long kb = -1;
    size_t n = strlen(key);
    FILE *f = fopen("/proc/self/status", "r");
    if (!f) return -1;
    while (fgets(line, sizeof line, f))
        if (strncmp(line, key, n) == 0) { kb = strtol(line + n, NULL, 10); break; }
    fclose(f);
    return kb;
}

/* Resets VmHWM to the current RSS; returns 1 when it worked. */
static int bench_reset_peak(void)
{
    FILE *f = fopen("/proc/self/clear_refs", "w");
    if (!f) return 0;
    if (fputs("5", f) < 0) { fclose(f); return 0; }
    return fclose(f) == 0;
}

static void bench_machine(void)
{
    char line[256];
    FILE *f = fopen("/proc/cpuinfo", "r");
    int cpus = 0;
    char model[256] = "unknown";
    if (f) {
        while (fgets(line, sizeof line, f)) {
            if (strncmp(line, "model name", 10) == 0 && strcmp(model, "unknown") == 0) {
                char *c = strchr(line, ':');
                if (c) { strncpy(model, c + 2, sizeof model - 1); model[strcspn(model, "\n")] = 0; }
            }
            if (strncmp(line, "processor", 9) == 0) cpus++;
        }
        fclose(f);
    }
    printf("machine: %s, %d logical cpus (single-threaded run)\n", model, cpus);
}

static int bench_cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static void bench_scene(int buildings, int runs)
{
    synth_options o = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    double tp[16], ts[16], cp[16], cs[16], t0, c0;
    long base_kb, peak_kb, total_kb;
    int i, reset;
    size_t planes = 0, segs = 0, unassigned = 0, k;
    o.seed = 42; o.building_count = buildings; o.max_levels = 3; o.density = 10.0;
    o.offset_x = 548875.0; o.offset_y = 4176972.0;
    t0 = bench_now_ms();
    if (synth_make(&o, &s) != 0) { printf("out of memory generating %d buildings\n", buildings); return; }
    printf("input: %zu points, %d buildings, 10 pts/m^2, sigma 0.05 m, UTM offset (generated in %.0f ms)\n",
           s.point_count, buildings, bench_now_ms() - t0);
    c = synth_cloud(&s);
    c.labels = NULL;
    reset = bench_reset_peak();
    base_kb = bench_status_kb("VmRSS:");
    if (runs > 16) runs = 16;
    for (i = 0; i < runs; ++i) {
        psimp_planes P;
        psimp_segment_set S;
        psimp_result r;
        t0 = bench_now_ms(); c0 = bench_cpu_ms();
        r = psimp_planes_detect(&c, NULL, &P);
        tp[i] = bench_now_ms() - t0; cp[i] = bench_cpu_ms() - c0;
        if (r != PSIMP_OK) { printf("planes: %s\n", psimp_result_string(r)); break; }
        t0 = bench_now_ms(); c0 = bench_cpu_ms();
        r = psimp_segments_extract(&c, &P, NULL, &S);
        ts[i] = bench_now_ms() - t0; cs[i] = bench_cpu_ms() - c0;
        if (r != PSIMP_OK) { printf("segments: %s\n", psimp_result_string(r)); psimp_planes_free(&P); break; }
        planes = P.plane_count; segs = S.count;
        for (unassigned = 0, k = 0; k < P.point_count; ++k) unassigned += P.labels[k] < 0;
        psimp_segment_set_free(&S);
        psimp_planes_free(&P);
    }
    if (i < runs) { synth_free(&s); return; }
    peak_kb = bench_status_kb("VmHWM:");
    qsort(tp, (size_t)runs, sizeof(double), bench_cmp);
    qsort(ts, (size_t)runs, sizeof(double), bench_cmp);
    qsort(cp, (size_t)runs, sizeof(double), bench_cmp);
    qsort(cs, (size_t)runs, sizeof(double), bench_cmp);
    printf("  planes=%zu unassigned=%zu segments=%zu\n", planes, unassigned, segs);
    printf("  median of %d runs: planes %.0f ms, segments %.0f ms, total %.0f ms (min %.0f + %.0f)\n", runs,
           tp[runs / 2], ts[runs / 2], tp[runs / 2] + ts[runs / 2], tp[0], ts[0]);
    printf("  median CPU time: planes %.0f ms, segments %.0f ms, total %.0f ms (wall time above includes waiting for a busy CPU)\n",
           cp[runs / 2], cs[runs / 2], cp[runs / 2] + cs[runs / 2]);
    total_kb = peak_kb;
    printf("  peak memory (VmHWM): %.0f bytes/point for the process%s", 1024.0 * (double)total_kb / (double)s.point_count,
           reset ? "" : " (peak not resettable: includes generation)");
    if (reset && base_kb > 0) printf(", %.0f bytes/point above the loaded scene", 1024.0 * (double)(peak_kb - base_kb) / (double)s.point_count);
    printf("\n");
    synth_free(&s);
}

int main(int argc, char **argv)
{
    int runs = argc > 1 ? atoi(argv[1]) : 3;
    if (runs < 1) runs = 1;
    printf("command: %s %d\n", argv[0], runs);
    bench_machine();
    bench_scene(46, runs);   /* ~1.0 M points */
    if (!getenv("BENCH_SMALL")) bench_scene(283, runs);  /* ~6.3 M points */
    return 0;
}
