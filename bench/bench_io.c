/* bench/bench_io.c - reading speed of a binary little-endian PLY of 10 million float points
 * (x y z), from a warm page cache, against a plain fread loop over the same file, with and
 * without the library's huge-page hint; then a double x y z PLY (checked bit-exact), an ASCII
 * PLY and a LAS figure. Prints MB/s (file bytes / time, median of runs) for wall and CPU time
 * (the machine may be shared: CPU time is the steadier figure), minor page faults and peak
 * memory (VmHWM).
 * usage: bench_io [POINTS] [DIR]   (default 10000000 points, files in /tmp). Never asserts.
 *        bench_io laz [FILE.laz[=FILE.las] ...]   LAZ decoding only: points per second (CPU time,
 *        median of 7 runs, one core) of psimp_pointcloud_read_memory, by default on
 *        tests/data/autzen_trim.laz; with =FILE.las the cloud is also compared with the LAS one.
 *        bench_io laz14 FILE.laz ...   the same for LAS 1.4 layered LAZ: each file's records (point
 *        formats 1 or 3) become point format 6 to 10 records (returns, flags, scan angle carried
 *        over; with a format 1 file only 6 and 9, which have no colour), written by the test writer
 *        (tests/fuzz/laz_samples.h) in chunks of 50,000. Formats 8 and 10 take the red channel as
 *        near infrared; formats 9 and 10 get made-up wave packets (descriptor 1, packets of 256
 *        bytes one after the other, a return point that cycles through 8 values, no direction).
 *        bench_io lazstep   the arithmetic decoder alone on random bytes: nanoseconds (CPU) per
 *        decode step of an adaptive model of 3, 33 or 256 symbols and of a bit model, for one
 *        stream, and for two independent streams decoded step by step in turn. A step's latency
 *        bounds a chunk's decoding (every step waits for the one before); the second figure shows
 *        what independent streams overlap. */
#define _DEFAULT_SOURCE /* madvise, clock_gettime, getrusage */
#include <sys/mman.h>
#include <sys/resource.h>
/* The library's optional hint for large output blocks (see >>io): transparent huge pages cut the
 * first-touch page faults that dominate reading 10 M points. Switched per run, to print both. */
static int bench_hint = 1;
static void bench_advise(void *p, size_t bytes)
{
    if (bench_hint) (void)madvise(p, bytes, MADV_HUGEPAGE);
}
#define POLYSIMP_ADVISE_LARGE(ptr, bytes) bench_advise((ptr), (bytes))
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "bench_util.h"
#include "fuzz/io_samples.h" /* the LAS writer of the tests (needs -Itests, as the Makefile gives) */
#include "fuzz/laz_samples.h" /* and their LAZ 1.4 writer */

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static long minor_faults(void)
{
    struct rusage u;
    return getrusage(RUSAGE_SELF, &u) == 0 ? u.ru_minflt : 0;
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

/* A double x y z PLY of n points whose values a float cannot hold; xyz keeps what was written. */
static int write_double_ply(const char *path, size_t n, double *xyz)
{
    FILE *f = fopen(path, "wb");
    size_t i;
    if (!f) return 0;
    fprintf(f, "ply\nformat binary_little_endian 1.0\nelement vertex %lu\nproperty double x\nproperty double y\n"
               "property double z\nend_header\n", (unsigned long)n);
    for (i = 0; i < n; ++i) {
        xyz[3 * i] = 500000.0 + (double)i / 3.0;
        xyz[3 * i + 1] = 5000000.0 + 1.0 / (double)(i + 7);
        xyz[3 * i + 2] = 0.1 * (double)(i % 1000) + 1e-9;
    }
    if (n) fwrite(xyz, 3 * sizeof(double), n, f);
    return fclose(f) == 0;
}
/* The floor of any reader that returns 24 bytes per point: first touch of a new block that size. */
static double touch_new_block(size_t bytes)
{
    double t0 = cpu_s();
    unsigned char *p = (unsigned char *)malloc(bytes);
    if (!p) return -1;
    memset(p, 1, bytes);
    if (p[bytes / 2] != 1) printf(" ");
    free(p);
    return cpu_s() - t0;
}
/* Wall and CPU seconds and minor faults of one psimp_pointcloud_load; 0 on failure. */
static int timed_load(const char *path, double *wall, double *cpu, long *faults, psimp_pointcloud *c)
{
    psimp_diag d;
    double t0 = now_s(), c0 = cpu_s();
    long f0 = minor_faults();
    if (psimp_pointcloud_load(path, NULL, c, &d) != PSIMP_OK) { printf("read failed: %s\n", d.message); return 0; }
    *wall = now_s() - t0;
    *cpu = cpu_s() - c0;
    *faults = minor_faults() - f0;
    return 1;
}
static void print_load(const char *what, double mb, double *tw, double *tc, int runs, long faults)
{
    double w = median(tw, runs), c = median(tc, runs); /* median sorts: [0] is then the best run */
    printf("%-40s median %7.1f ms, %5.0f MB/s wall; %7.1f ms, %5.0f MB/s CPU (best %5.0f MB/s); %ld minor faults\n",
           what, 1e3 * w, mb / w, 1e3 * c, mb / c, mb / tc[0], faults);
}

static unsigned char *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    unsigned char *p;
    long sz;
    if (!f) return NULL;
    if (fseek(f, 0, SEEK_END) != 0 || (sz = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) { fclose(f); return NULL; }
    p = (unsigned char *)malloc((size_t)sz + 1);
    if (p && fread(p, 1, (size_t)sz, f) != (size_t)sz) { free(p); p = NULL; }
    fclose(f);
    *n = (size_t)sz;
    return p;
}
/* LAZ decoding speed of one file (from memory, so only the decoder is timed), and with `las`
 * the check that it reads to the same cloud as the uncompressed file. */
static void bench_laz(const char *laz, const char *las)
{
    size_t n = 0, i;
    unsigned char *p = slurp(laz, &n);
    double tc[7], tw[7], mc;
    int k, runs = 7;
    psimp_pointcloud c, l;
    psimp_diag d;
    if (!p) { printf("LAZ %s: cannot read\n", laz); return; }
    for (k = 0; k < runs; ++k) {
        double t0 = now_s(), c0 = cpu_s();
        if (psimp_pointcloud_read_memory(p, n, PSIMP_FORMAT_LAS, NULL, &c, &d) != PSIMP_OK) { printf("LAZ %s: %s\n", laz, d.message); free(p); return; }
        tc[k] = cpu_s() - c0;
        tw[k] = now_s() - t0;
        if (k + 1 < runs) psimp_pointcloud_free(&c);
    }
    mc = median(tc, runs); /* sorts: tc[0] is then the best run */
    printf("LAZ %s: point format %d, %lu points, %.2f MB: CPU median %.1f ms, %.2f M points/s (best %.2f); wall median %.1f ms\n",
           laz, (int)(p[104] & 0x3F), (unsigned long)c.count, (double)n / 1e6, 1e3 * mc, (double)c.count / 1e6 / mc,
           (double)c.count / 1e6 / tc[0], 1e3 * median(tw, runs));
    if (las) {
        size_t same = 0;
        if (psimp_pointcloud_load(las, NULL, &l, &d) != PSIMP_OK) printf("  %s: %s\n", las, d.message);
        else {
            if (l.count == c.count)
                for (i = 0; i < c.count; ++i)
                    same += !memcmp(c.xyz + 3 * i, l.xyz + 3 * i, 3 * sizeof(double)) && c.classification[i] == l.classification[i] &&
                            c.returns[i] == l.returns[i];
            printf("  same points as %s (x y z, classification, returns): %s (%lu of %lu)\n", las,
                   same == c.count && l.count == c.count ? "yes" : "NO", (unsigned long)same, (unsigned long)l.count);
            psimp_pointcloud_free(&l);
        }
    }
    psimp_pointcloud_free(&c);
    free(p);
}

/* Collects the records of a LAZ file (the decoder's visitor). */
typedef struct laz_recs { unsigned char *p; size_t n, cap, reclen; } laz_recs;
static psimp_result laz_recs_visit(void *user, const unsigned char *rec)
{
    laz_recs *r = (laz_recs *)user;
    if (r->n == r->cap) {
        unsigned char *q = (unsigned char *)realloc(r->p, (r->cap = r->cap ? 2 * r->cap : 4096) * r->reclen);
        if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
        r->p = q;
    }
    memcpy(r->p + r->n++ * r->reclen, rec, r->reclen);
    return PSIMP_OK;
}
/* LAS 1.4 layered LAZ speed: the records of a format 1 or 3 LAZ file as formats 6 to 10. */
static void bench_laz14(const char *path)
{
    size_t n = 0, i;
    unsigned char *p = slurp(path, &n), *out;
    psimp__io_src s;
    psimp__io_las_info li;
    psimp__laz z;
    psimp_diag d;
    laz_recs rr;
    int fmt;
    char tmp[] = "/tmp/bench_laz14.laz";
    if (!p) { printf("LAZ %s: cannot read\n", path); return; }
    memset(&li, 0, sizeof(li)); memset(&z, 0, sizeof(z)); memset(&rr, 0, sizeof(rr));
    psimp__io_src_memory(&s, p, n, NULL);
    if (psimp__io_las_header(&s, &li, &d) || (li.fmt != 1 && li.fmt != 3) || !li.laz) { printf("LAZ %s: not a LAZ file of point format 1 or 3\n", path); free(p); return; }
    rr.reclen = li.reclen;
    if (psimp__io_laz_open(&s, &li, &z, &d) || psimp__laz_read(&s, &li, &z, laz_recs_visit, &rr, &d)) { printf("LAZ %s: %s\n", path, d.message); psimp__laz_free(&z); free(rr.p); free(p); return; }
    psimp__laz_free(&z);
    for (fmt = 6; fmt <= 10; ++fmt) {
        /* colour (6 bytes, 8 with near infrared) then the wave packet (29 bytes) after the 30 of point14 */
        unsigned rgb = fmt == 7 ? 6u : fmt == 8 || fmt == 10 ? 8u : 0u, rl = 30u + rgb + (fmt >= 9 ? 29u : 0u);
        sb o = {0, 0, 0};
        FILE *f;
        if (rgb && li.fmt != 3) continue;
        out = (unsigned char *)calloc(rr.n ? rr.n : 1, rl);
        for (i = 0; out && i < rr.n; ++i) {
            const unsigned char *a = rr.p + i * rr.reclen;
            unsigned char *b = out + i * rl;
            int angle = (int)(signed char)(a[16] >= 128 ? a[16] - 256 : a[16]) * 167; /* degrees to 0.006-degree steps */
            memcpy(b, a, 14);
            b[14] = (unsigned char)((a[14] & 7u) | (((a[14] >> 3) & 7u) << 4));
            b[15] = (unsigned char)((a[15] >> 5) | (((a[14] >> 6) & 1u) << 6) | ((a[14] >> 7) << 7));
            b[16] = (unsigned char)(a[15] & 31u);
            b[17] = a[17];
            psimp__laz_put16(b + 18, (unsigned)(angle & 0xFFFF));
            memcpy(b + 20, a + 18, 2);
            memcpy(b + 22, a + 20, 8);
            if (rgb) memcpy(b + 30, a + 28, 6);
            if (rgb == 8) memcpy(b + 36, a + 28, 2);
            if (fmt >= 9) {
                unsigned char *w = b + 30 + rgb;
                w[0] = 1;
                psimp__laz_put32(w + 1, (uint32_t)(i * 256u));
                psimp__laz_put32(w + 9, 256u);
                psimp__laz_put32(w + 13, (uint32_t)(1000u + (i & 7u)));
            }
        }
        if (!out || !laz_write14(&o, fmt, 0, out, rr.n, 50000u, 0, 3) || !(f = fopen(tmp, "wb"))) { printf("LAZ %s: cannot write the 1.4 copy\n", path); }
        else {
            fwrite(o.p, 1, o.n, f);
            fclose(f);
            printf("LAZ 1.4 copy of %s (point format %d, %.2f MB, test writer):\n  ", path, fmt, (double)o.n / 1e6);
            bench_laz(tmp, NULL);
            remove(tmp);
        }
        sb_free(&o);
        free(out);
    }
    free(rr.p); free(p);
}

/* See lazstep in the usage above. */
static void bench_lazstep(void)
{
    static const unsigned ns[4] = {3, 33, 256, 0}; /* 0: the bit model */
    size_t nb = 1u << 23, i, steps = 2000000;
    unsigned char *b = (unsigned char *)malloc(nb);
    uint64_t st = 1;
    int k;
    if (!b) return;
    for (i = 0; i < nb; ++i) { st = st * 6364136223846793005ull + 1442695040888963407ull; b[i] = (unsigned char)(st >> 56); }
    for (k = 0; k < 4; ++k) {
        psimp__laz_model m[2];
        psimp__laz_bit bm[2];
        psimp__laz_ac a[2];
        unsigned long sink = 0;
        double t0, t1, t2;
        int j;
        for (j = 0; j < 2; ++j) {
            if (ns[k] && psimp__laz_model_alloc(NULL, &m[j], ns[k])) { free(b); return; }
            if (ns[k]) psimp__laz_model_init(&m[j]);
            psimp__laz_bit_init(&bm[j]);
            psimp__laz_ac_init(&a[j], b + j * (nb / 2), b + (j + 1) * (nb / 2));
        }
        t0 = cpu_s();
        for (i = 0; i < steps; ++i) sink += ns[k] ? psimp__laz_sym(&a[0], &m[0]) : psimp__laz_bit_dec(&a[0], &bm[0]);
        t1 = cpu_s();
        for (i = 0; i < steps / 2; ++i) {
            sink += ns[k] ? psimp__laz_sym(&a[0], &m[0]) : psimp__laz_bit_dec(&a[0], &bm[0]);
            sink += ns[k] ? psimp__laz_sym(&a[1], &m[1]) : psimp__laz_bit_dec(&a[1], &bm[1]);
        }
        t2 = cpu_s();
        if (ns[k]) printf("model of %3u symbols", ns[k]);
        else printf("bit model          ");
        printf(": %.2f ns a step on one stream, %.2f ns on two streams in turn (symbol sum %lu%s)\n", 1e9 * (t1 - t0) / (double)steps,
               1e9 * (t2 - t1) / (double)steps, sink, a[0].bad || a[1].bad ? ", ran off the bytes" : "");
        for (j = 0; j < 2 && ns[k]; ++j) psimp__laz_model_free(NULL, &m[j]);
    }
    free(b);
}

int main(int argc, char **argv)
{
    if (argc > 1 && !strcmp(argv[1], "lazstep")) {
        print_machine();
        bench_lazstep();
        return 0;
    }
    if (argc > 1 && !strcmp(argv[1], "laz14")) {
        int i;
        print_machine();
        for (i = 2; i < argc; ++i) bench_laz14(argv[i]);
        return 0;
    }
    if (argc > 1 && !strcmp(argv[1], "laz")) {
        int i;
        print_machine();
        if (argc == 2) bench_laz("tests/data/autzen_trim.laz", NULL);
        for (i = 2; i < argc; ++i) {
            char buf[1024], *eq;
            snprintf(buf, sizeof(buf), "%s", argv[i]);
            eq = strchr(buf, '=');
            if (eq) *eq++ = 0;
            bench_laz(buf, eq);
        }
        return 0;
    }
    {
    size_t n = argc > 1 ? (size_t)strtoull(argv[1], NULL, 10) : 10000000u;
    const char *dir = argc > 2 ? argv[2] : "/tmp";
    const char *tun = getenv("GLIBC_TUNABLES");
    char path[512], path2[512];
    double tr[7], tc[7], tf[7], tw[7], tt[7], mb;
    int k, hint, runs = 7;
    long bytes, faults = 0;
    psimp_pointcloud c;
    psimp_diag d;
    snprintf(path, sizeof(path), "%s/bench_io_%lu.ply", dir, (unsigned long)n);
    snprintf(path2, sizeof(path2), "%s/bench_io_%lu_ascii.ply", dir, (unsigned long)n / 10);
    printf("bench_io: %s, binary_little_endian PLY of %lu float points (x y z), warm cache, %d runs\n",
           argv[0], (unsigned long)n, runs);
    print_machine();
    if (tun) printf("GLIBC_TUNABLES=%s (glibc.malloc.hugetlb=1 gives huge pages without the hint)\n", tun);
    if (!write_float_ply(path, n)) { printf("cannot write %s\n", path); return 0; }
    bytes = file_size(path);
    mb = (double)bytes / 1e6;
    fread_loop(path); /* warm the page cache */
    for (k = 0; k < runs; ++k) {
        tf[k] = fread_loop(path);
        tw[k] = fread_whole(path, bytes);
        tt[k] = touch_new_block(24 * n);
    }
    printf("file %s: %.1f MB\n", path, mb);
    median(tf, runs);
    median(tw, runs);
    median(tt, runs);
    printf("plain fread loop (1 MiB buffer):         median %7.1f ms, %5.0f MB/s (best %5.0f MB/s)\n", 1e3 * median(tf, runs), mb / median(tf, runs), mb / tf[0]);
    printf("plain fread of the whole file (new buffer): median %7.1f ms, %5.0f MB/s (best %5.0f MB/s)\n", 1e3 * median(tw, runs), mb / median(tw, runs), mb / tw[0]);
    printf("first touch of a new %.0f MB block (the output, memset), CPU: median %7.1f ms, so at most %5.0f MB/s without huge pages\n",
           24.0 * (double)n / 1e6, 1e3 * median(tt, runs), mb / median(tt, runs));
    for (hint = 0; hint < 2; ++hint) {
        bench_hint = hint;
        for (k = 0; k < runs; ++k) {
            if (!timed_load(path, &tr[k], &tc[k], &faults, &c)) return 0;
            psimp_pointcloud_free(&c);
        }
        print_load(hint ? "psimp_pointcloud_load, huge-page hint:" : "psimp_pointcloud_load, no hint:", mb, tr, tc, runs, faults);
    }
    printf("peak memory (VmHWM) %ld KiB (output %.0f MB of doubles)\n", peak_kb(), 24.0 * (double)n / 1e6);
    { /* double x y z, a third of the points: read back bit for bit */
        size_t m = n / 3, i, same = 0;
        double *xyz = (double *)malloc(3 * (m ? m : 1) * sizeof(double)), dmb;
        char path4[512];
        snprintf(path4, sizeof(path4), "%s/bench_io_%lu_double.ply", dir, (unsigned long)m);
        if (!xyz || !write_double_ply(path4, m, xyz)) { printf("cannot write %s\n", path4); return 0; }
        dmb = (double)file_size(path4) / 1e6;
        for (k = 0; k < runs; ++k) {
            if (!timed_load(path4, &tr[k], &tc[k], &faults, &c)) return 0;
            if (k == 0 && c.count == m)
                for (i = 0; i < 3 * m; ++i) same += memcmp(&c.xyz[i], &xyz[i], sizeof(double)) == 0;
            psimp_pointcloud_free(&c);
        }
        printf("double x y z PLY, %lu points, %.1f MB, huge-page hint: bit-exact %s (%lu of %lu values)\n", (unsigned long)m,
               dmb, same == 3 * m ? "yes" : "NO", (unsigned long)same, (unsigned long)(3 * m));
        print_load("  psimp_pointcloud_load:", dmb, tr, tc, runs, faults);
        free(xyz);
        remove(path4);
    }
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
        printf("ASCII PLY (%%.17g doubles, huge-page hint), %lu points, %.1f MB: median %.1f ms, %.0f MB/s, %.1f Mpoints/s\n",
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
        printf("LAS 1.2 format 1 (huge-page hint), %lu points, %.1f MB: median %.1f ms, %.0f MB/s\n", (unsigned long)m,
               (double)bytes / 1e6, 1e3 * median(tr, 5), (double)bytes / 1e6 / median(tr, 5));
        remove(path3);
    }
    remove(path);
    remove(path2);
    bench_laz("tests/data/autzen_trim.laz", NULL);
    return 0;
    }
}
