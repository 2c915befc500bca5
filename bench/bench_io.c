/* bench/bench_io.c - reading speed of a binary little-endian PLY of 10 million float points
 * (x y z), from a warm page cache, against a plain fread loop over the same file; also an ASCII
 * PLY and LAS figure. Prints MB/s (file bytes / time, median of runs) and peak memory (VmHWM).
 * usage: bench_io [POINTS] [DIR]   (default 10000000 points, files in /tmp). Never asserts. */
#define _DEFAULT_SOURCE /* madvise, clock_gettime */
#include <sys/mman.h>
/* The library's optional hint for large output blocks (see >>io): transparent huge pages cut the
 * first-touch page faults that dominate reading 10 M points. Build with -DBENCH_NO_HINT to compare. */
#ifndef BENCH_NO_HINT
#define POLYSIMP_ADVISE_LARGE(ptr, bytes) ((void)madvise((ptr), (bytes), MADV_HUGEPAGE))
#endif
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "fuzz/io_samples.h" /* the LAS writer of the tests (needs -Itests, as the Makefile gives) */

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static long peak_kb(void)
{
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long kb = 0;
    if (!f) return 0;
    while (fgets(line, sizeof(line), f))
        if (!strncmp(line, "VmHWM:", 6)) kb = atol(line + 6);
    fclose(f);
    return kb;
}
/* The machine: CPU model, online CPUs and the load average (other work skews the figures). */
static void print_machine(void)
{
    char line[256], model[128] = "unknown";
    int cpus = 0;
    FILE *f = fopen("/proc/cpuinfo", "r");
    if (f) {
        while (fgets(line, sizeof(line), f))
            if (!strncmp(line, "model name", 10)) {
                char *c = strchr(line, ':');
                ++cpus;
                if (c) { snprintf(model, sizeof(model), "%s", c + 2); model[strcspn(model, "\n")] = 0; }
            }
        fclose(f);
    }
    printf("machine: %s, %d CPUs", model, cpus);
    f = fopen("/proc/loadavg", "r");
    if (f && fgets(line, sizeof(line), f)) { line[strcspn(line, "\n")] = 0; printf(", load average %s", line); }
    if (f) fclose(f);
    printf("\n");
}
static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}
/* Sorts v (so v[0] is then the best run) and returns the median. */
static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof(double), cmp_d);
    return v[n / 2];
}
static long file_size(const char *path)
{
    FILE *f = fopen(path, "rb");
    long n;
    if (!f) return -1;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fclose(f);
    return n;
}
static int write_float_ply(const char *path, size_t n)
{
    FILE *f = fopen(path, "wb");
    size_t i;
    float row[3];
    unsigned long long s = 12345;
    if (!f) return 0;
    fprintf(f, "ply\nformat binary_little_endian 1.0\nelement vertex %lu\nproperty float x\nproperty float y\n"
               "property float z\nend_header\n", (unsigned long)n);
    for (i = 0; i < n; ++i) {
        s = s * 6364136223846793005ULL + 1442695040888963407ULL;
        row[0] = (float)(s >> 40) * 0.001f;
        row[1] = (float)((s >> 20) & 0xFFFFF) * 0.001f;
        row[2] = (float)(s & 0xFFFFF) * 0.0001f;
        fwrite(row, sizeof(row), 1, f);
    }
    return fclose(f) == 0;
}
/* The usual "read the whole file into a new buffer" (pays the page faults of the buffer). */
static double fread_whole(const char *path, long bytes)
{
    double t0 = now_s();
    FILE *f = fopen(path, "rb");
    unsigned char *buf = (unsigned char *)malloc((size_t)bytes);
    size_t got = 0;
    if (f && buf) got = fread(buf, 1, (size_t)bytes, f);
    if (f) fclose(f);
    if (got && buf[got - 1] == 1) printf(" ");
    free(buf);
    return now_s() - t0;
}
static double fread_loop(const char *path)
{
    static unsigned char buf[1 << 20];
    double t0 = now_s();
    FILE *f = fopen(path, "rb");
    size_t got, sum = 0;
    if (!f) return -1;
    while ((got = fread(buf, 1, sizeof(buf), f)) > 0) sum += buf[got - 1];
    fclose(f);
    if (sum == 1) printf(" ");
    return now_s() - t0;
}

int main(int argc, char **argv)
{
    size_t n = argc > 1 ? (size_t)strtoull(argv[1], NULL, 10) : 10000000u;
    const char *dir = argc > 2 ? argv[2] : "/tmp";
    char path[512], path2[512];
    double tr[7], tf[7], tw[7], mb;
    int k, runs = 7;
    long bytes;
    psimp_pointcloud c;
    psimp_diag d;
    snprintf(path, sizeof(path), "%s/bench_io_%lu.ply", dir, (unsigned long)n);
    snprintf(path2, sizeof(path2), "%s/bench_io_%lu_ascii.ply", dir, (unsigned long)n / 10);
    printf("bench_io: %s, binary_little_endian PLY of %lu float points (x y z), warm cache, %d runs\n",
           argv[0], (unsigned long)n, runs);
    print_machine();
#ifdef POLYSIMP_ADVISE_LARGE
    printf("transparent huge page hint: on, through POLYSIMP_ADVISE_LARGE (build with -DBENCH_NO_HINT to compare)\n");
#else
    printf("transparent huge page hint: off\n");
#endif
    if (!write_float_ply(path, n)) { printf("cannot write %s\n", path); return 0; }
    bytes = file_size(path);
    mb = (double)bytes / 1e6;
    fread_loop(path); /* warm the page cache */
    for (k = 0; k < runs; ++k) {
        double t0;
        tf[k] = fread_loop(path);
        tw[k] = fread_whole(path, bytes);
        t0 = now_s();
        if (psimp_pointcloud_load(path, NULL, &c, &d) != PSIMP_OK) { printf("read failed: %s\n", d.message); return 0; }
        tr[k] = now_s() - t0;
        psimp_pointcloud_free(&c);
    }
    printf("file %s: %.1f MB\n", path, mb);
    median(tf, runs); /* sorts: [0] is the best run */
    median(tw, runs);
    median(tr, runs);
    printf("plain fread loop (1 MiB buffer):      median %7.1f ms, %5.0f MB/s (best %5.0f MB/s)\n", 1e3 * median(tf, runs), mb / median(tf, runs), mb / tf[0]);
    printf("plain fread of the whole file (new buffer): median %7.1f ms, %5.0f MB/s (best %5.0f MB/s)\n", 1e3 * median(tw, runs), mb / median(tw, runs), mb / tw[0]);
    printf("psimp_pointcloud_load:                median %7.1f ms, %5.0f MB/s (best %5.0f MB/s)\n", 1e3 * median(tr, runs), mb / median(tr, runs), mb / tr[0]);
    printf("peak memory (VmHWM) %ld KiB (output %.0f MB of doubles)\n", peak_kb(), 24.0 * (double)n / 1e6);
    { /* ASCII, a tenth of the points, written by the library */
        psimp_pointcloud a;
        size_t i;
        memset(&a, 0, sizeof(a));
        if (psimp_pointcloud_load(path, NULL, &c, &d) != PSIMP_OK) return 0;
        a.count = c.count / 10;
        a.xyz = c.xyz;
        if (psimp_pointcloud_save_ply(path2, &a, NULL, 1, &d) != PSIMP_OK) { printf("ascii write failed\n"); return 0; }
        psimp_pointcloud_free(&c);
        bytes = file_size(path2);
        for (i = 0; i < 3; ++i) {
            double t0 = now_s();
            if (psimp_pointcloud_load(path2, NULL, &c, &d) != PSIMP_OK) return 0;
            tr[i] = now_s() - t0;
            psimp_pointcloud_free(&c);
        }
        printf("ASCII PLY (%%.17g doubles), %lu points, %.1f MB: median %.1f ms, %.0f MB/s, %.1f Mpoints/s\n",
               (unsigned long)a.count, (double)bytes / 1e6, 1e3 * median(tr, 3), (double)bytes / 1e6 / median(tr, 3),
               (double)a.count / 1e6 / median(tr, 3));
    }
    { /* LAS 1.2 point format 1 (28-byte records), a third of the points */
        sb b = {0, 0, 0};
        size_t m = n / 3, i;
        double *xyz = (double *)malloc(3 * m * sizeof(double));
        unsigned char *cls = (unsigned char *)malloc(m);
        FILE *f;
        char path3[512];
        if (!xyz || !cls) return 0;
        for (i = 0; i < m; ++i) {
            xyz[3 * i] = 500000.0 + (double)(i % 1000); xyz[3 * i + 1] = 5000000.0 + (double)(i / 1000) * 0.01;
            xyz[3 * i + 2] = 100.0 + (double)(i % 7); cls[i] = (unsigned char)(i % 3 ? 6 : 2);
        }
        sample_las(&b, 2, 1, m, xyz, cls, 0, (uint32_t)m, 0);
        free(xyz);
        free(cls);
        snprintf(path3, sizeof(path3), "%s/bench_io_%lu.las", dir, (unsigned long)m);
        f = fopen(path3, "wb");
        if (!f) return 0;
        fwrite(b.p, 1, b.n, f);
        fclose(f);
        bytes = (long)b.n;
        sb_free(&b);
        for (i = 0; i < 5; ++i) {
            double t0 = now_s();
            if (psimp_pointcloud_load(path3, NULL, &c, &d) != PSIMP_OK) { printf("LAS read failed: %s\n", d.message); return 0; }
            tr[i] = now_s() - t0;
            psimp_pointcloud_free(&c);
        }
        printf("LAS 1.2 format 1, %lu points, %.1f MB: median %.1f ms, %.0f MB/s\n", (unsigned long)m,
               (double)bytes / 1e6, 1e3 * median(tr, 5), (double)bytes / 1e6 / median(tr, 5));
        remove(path3);
    }
    remove(path);
    remove(path2);
    return 0;
}
