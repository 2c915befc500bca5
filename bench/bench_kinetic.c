/* bench/bench_kinetic.c - speed and memory of the kinetic partition (paper 5) on building-like,
 * random, all-parallel, mostly parallel (10 perpendicular), street-grid and star segment sets of
 * 213, 813, 1681, 10,000 and 100,000 segments. Prints segments, polygons,
 * median wall-clock milliseconds over several runs (also the minimum, and the median CPU time of
 * the process, which a loaded machine does not inflate), and the peak resident memory (VmHWM,
 * cumulative over the program). Never asserts.
 * Build: cc -std=c99 -O2 -Ibuild/h_kin2 bench/bench_kinetic.c -o build/bench_kinetic -lm
 * Run:   build/bench_kinetic [max_n]      (default 100000) */
#define _POSIX_C_SOURCE 200809L
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>

static unsigned long long rng = 0x9E3779B97F4A7C15ull;
static double uni(void)
{
    rng ^= rng >> 12; rng ^= rng << 25; rng ^= rng >> 27;
    return (double)((rng * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}
static double range(double a, double b) { return a + (b - a) * uni(); }

static double clock_ms(clockid_t id)
{
    struct timespec t;
    clock_gettime(id, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}
static double now_ms(void) { return clock_ms(CLOCK_MONOTONIC); }
/* CPU time of this process: shows what a loaded machine adds to the wall-clock figures. */
static double cpu_ms(void) { return clock_ms(CLOCK_PROCESS_CPUTIME_ID); }
static long vmhwm_kb(void)
{
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long kb = -1;
    if (!f) return -1;
    while (fgets(line, sizeof(line), f))
        if (strncmp(line, "VmHWM:", 6) == 0) kb = atol(line + 6);
    fclose(f);
    return kb;
}

static void push(psimp_segment2 *s, size_t *n, size_t cap, double x0, double y0, double x1, double y1)
{
    if (*n >= cap) return;
    s[*n].x0 = x0; s[*n].y0 = y0; s[*n].x1 = x1; s[*n].y1 = y1;
    (*n)++;
}
/* One edge of a building, from (ax, ay) to (bx, by), detected as 1 to 3 collinear pieces with gaps,
 * sometimes with centimetre noise (nearly orthogonal, not exactly). */
static void edge(psimp_segment2 *s, size_t *n, size_t cap, double ax, double ay, double bx, double by)
{
    int pieces = 1 + (int)range(0, 3), i;
    double t0 = 0.0, noise = uni() < 0.5 ? 0.02 : 0.0;
    for (i = 0; i < pieces; ++i) {
        double t1 = (i + 1 == pieces) ? 1.0 : t0 + (1.0 - t0) * range(0.3, 0.7);
        double u0 = t0 + (i ? range(0.0, 0.05) : 0.0), u1 = t1 - (i + 1 < pieces ? range(0.0, 0.05) : 0.0);
        if (u1 - u0 > 0.01)
            push(s, n, cap, ax + u0 * (bx - ax) + range(-noise, noise), ay + u0 * (by - ay) + range(-noise, noise),
                 ax + u1 * (bx - ax) + range(-noise, noise), ay + u1 * (by - ay) + range(-noise, noise));
        t0 = t1;
    }
}
/* Building-like scene: rotated rectangles 8 to 50 m, footprint edges in pieces, roof edges inside,
 * short details of 0.5 to 3 m; about 25 m^2 of scene per segment. */
static size_t make_buildings(psimp_segment2 *s, size_t cap)
{
    size_t n = 0;
    double side = sqrt((double)cap * 120.0);
    while (n < cap) {
        double cx = range(0, side), cy = range(0, side), th = uni() < 0.5 ? 0.0 : range(0, 3.14159265);
        double w = range(8, 50), h = range(8, 30), c = cos(th), sn = sin(th);
        double px[4], py[4];
        int i;
        double lx[4] = {-0.5, 0.5, 0.5, -0.5}, ly[4] = {-0.5, -0.5, 0.5, 0.5};
        for (i = 0; i < 4; ++i) {
            px[i] = cx + c * lx[i] * w - sn * ly[i] * h;
            py[i] = cy + sn * lx[i] * w + c * ly[i] * h;
        }
        for (i = 0; i < 4; ++i) edge(s, &n, cap, px[i], py[i], px[(i + 1) & 3], py[(i + 1) & 3]);
        /* a ridge along the long side and a few short details */
        edge(s, &n, cap, cx - c * 0.4 * w, cy - sn * 0.4 * w, cx + c * 0.4 * w, cy + sn * 0.4 * w);
        for (i = 0; i < 3; ++i) {
            double ox = range(-0.4, 0.4) * w, oy = range(-0.4, 0.4) * h, l = range(0.5, 3.0);
            double x0 = cx + c * ox - sn * oy, y0 = cy + sn * ox + c * oy;
            int ortho = uni() < 0.5;
            push(s, &n, cap, x0, y0, x0 + l * (ortho ? -sn : c), y0 + l * (ortho ? c : sn));
        }
    }
    return n;
}
/* Random segments, lengths 0.5 to 50 m, random directions, in a square of the same density. */
static size_t make_random(psimp_segment2 *s, size_t cap)
{
    size_t i;
    double side = sqrt((double)cap * 120.0);
    for (i = 0; i < cap; ++i) {
        double x = range(0, side), y = range(0, side), a = range(0, 6.2831853), l = range(0.5, 50.0);
        s[i].x0 = x; s[i].y0 = y; s[i].x1 = x + l * cos(a); s[i].y1 = y + l * sin(a);
    }
    return cap;
}

/* All parallel (the pathological case of the lazy walk): one direction, lengths 0.5 to 50 m. */
static size_t make_parallel(psimp_segment2 *s, size_t cap)
{
    size_t i;
    double side = sqrt((double)cap * 120.0), c = cos(0.3), sn = sin(0.3);
    for (i = 0; i < cap; ++i) {
        double x = range(0, side), y = range(0, side), l = range(0.5, 50.0);
        s[i].x0 = x; s[i].y0 = y; s[i].x1 = x + l * c; s[i].y1 = y + l * sn;
    }
    return cap;
}

/* Mostly parallel: the all-parallel set with its last 10 segments perpendicular (the long
 * parallel rays are crossed by a few lines only). */
static size_t make_mostly_parallel(psimp_segment2 *s, size_t cap)
{
    size_t i, n = make_parallel(s, cap);
    for (i = n > 10 ? n - 10 : 0; i < n; ++i) {
        double l = range(0.5, 50.0);
        s[i].x1 = s[i].x0 - l * sin(0.3); s[i].y1 = s[i].y0 + l * cos(0.3);
    }
    return n;
}

/* Street grid: axis-aligned lines every 10 m, each block side a segment with gaps at both ends
 * (many collinear pieces per line, T and X junctions). */
static size_t make_grid(psimp_segment2 *s, size_t cap)
{
    size_t g = 1, i, j, n = 0;
    while (2 * g * (g + 1) < cap) g++;
    for (i = 0; i <= g && n < cap; ++i)
        for (j = 0; j < g && n < cap; ++j) {
            double a = range(0.5, 3.0), b = range(7.0, 9.5);
            push(s, &n, cap, 10.0 * (double)j + a, 10.0 * (double)i, 10.0 * (double)j + b, 10.0 * (double)i);
            push(s, &n, cap, 10.0 * (double)i, 10.0 * (double)j + a, 10.0 * (double)i, 10.0 * (double)j + b);
        }
    return n;
}

/* Stars: centres of 6 to 16 rays of 2 to 15 m (near-concurrent: they start 0.3 m from the centre),
 * at the density of the random set. */
static size_t make_stars(psimp_segment2 *s, size_t cap)
{
    size_t n = 0;
    double side = sqrt((double)cap * 120.0);
    while (n < cap) {
        double cx = range(0, side), cy = range(0, side), a0 = range(0, 6.2831853);
        int rays = 6 + (int)range(0, 11), q;
        for (q = 0; q < rays; ++q) {
            double a = a0 + q * 6.2831853 / rays, l = range(2.0, 15.0);
            push(s, &n, cap, cx + 0.3 * cos(a), cy + 0.3 * sin(a), cx + l * cos(a), cy + l * sin(a));
        }
    }
    return n;
}

/* First line of /proc/<file> that starts with `key` (or the whole first line when key is ""). */
static void proc_line(const char *path, const char *key, char *out, size_t cap)
{
    FILE *f = fopen(path, "r");
    char line[256];
    out[0] = '\0';
    if (!f) return;
    while (fgets(line, sizeof(line), f))
        if (strncmp(line, key, strlen(key)) == 0) {
            size_t n = strcspn(line, "\n");
            if (n >= cap) n = cap - 1;
            memcpy(out, line, n);
            out[n] = '\0';
            break;
        }
    fclose(f);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void run(const char *kind, psimp_segment2 *s, size_t n, int K, int runs)
{
    double t[9], c[9];
    int r;
    size_t faces = 0, lines = 0;
    psimp_kinetic_options o = psimp_kinetic_options_default();
    o.crossings = K;
    for (r = 0; r < runs; ++r) {
        psimp_partition p;
        psimp_result res;
        double t0 = now_ms(), c0 = cpu_ms();
        res = psimp_kinetic_partition(s, n, &o, &p, NULL);
        t[r] = now_ms() - t0;
        c[r] = cpu_ms() - c0;
        if (res != PSIMP_OK) { printf("%s n=%lu: error %s\n", kind, (unsigned long)n, psimp_result_string(res)); return; }
        faces = p.face_count; lines = p.line_count;
        psimp_partition_free(&p);
    }
    qsort(t, (size_t)runs, sizeof(double), cmp_double);
    qsort(c, (size_t)runs, sizeof(double), cmp_double);
    printf("%-13s K=%d segments=%-7lu lines=%-7lu polygons=%-8lu median_ms=%-9.2f min_ms=%-9.2f median_cpu_ms=%-9.2f "
           "runs=%d vmhwm_kb=%ld\n", kind, K, (unsigned long)n, (unsigned long)lines, (unsigned long)faces, t[runs / 2], t[0],
           c[runs / 2], runs, vmhwm_kb());
    fflush(stdout);
}

int main(int argc, char **argv)
{
    static const size_t sizes[5] = {213, 813, 1681, 10000, 100000};
    size_t max_n = argc > 1 ? (size_t)atol(argv[1]) : 100000, i;
    psimp_segment2 *s = (psimp_segment2 *)malloc(100000 * sizeof(psimp_segment2));
    if (!s) return 1;
    char cpu[256], load[256];
    proc_line("/proc/cpuinfo", "model name", cpu, sizeof(cpu));
    proc_line("/proc/loadavg", "", load, sizeof(load));
    printf("bench_kinetic: psimp_kinetic_partition, polysimp %s, median of several runs\n", psimp_version_string());
    printf("machine: %s; load average at start: %s\n", cpu, load);
    for (i = 0; i < 5 && sizes[i] <= max_n; ++i) {
        int runs = sizes[i] <= 1681 ? 9 : (sizes[i] <= 10000 ? 5 : 3);
        size_t n;
        rng = 1234567 + i;
        n = make_buildings(s, sizes[i]);
        run("building-like", s, n, 0, runs);
        run("building-like", s, n, 2, runs);
        rng = 7654321 + i;
        n = make_random(s, sizes[i]);
        run("random", s, n, 0, runs);
        rng = 55555 + i;
        n = make_parallel(s, sizes[i]);
        run("all-parallel", s, n, 0, runs);
        rng = 55555 + i; /* the same set, 10 of its segments turned */
        n = make_mostly_parallel(s, sizes[i]);
        run("mostly-par", s, n, 0, runs);
        rng = 3141 + i;
        n = make_grid(s, sizes[i]);
        run("grid", s, n, 0, runs);
        rng = 2718 + i;
        n = make_stars(s, sizes[i]);
        run("stars", s, n, 0, runs);
    }
    free(s);
    return 0;
}
