/* bench/bench_util.h - what the benches share: peak resident memory of this process, clocks.
 * Define _POSIX_C_SOURCE (199309L or later) before any include for the clocks. */
#ifndef PSIMP_BENCH_UTIL_H
#define PSIMP_BENCH_UTIL_H
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#if defined(__GNUC__) || defined(__clang__)
#define BENCH_UNUSED __attribute__((unused))
#else
#define BENCH_UNUSED
#endif

/* Milliseconds of the monotonic wall clock. */
BENCH_UNUSED static double bench_wall_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return 1000.0 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}
/* Milliseconds of processor time of this process: the machine may be shared. */
BENCH_UNUSED static double bench_cpu_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return 1000.0 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}

/* VmHWM of /proc/self/status in KiB, 0 where it is not available. */
BENCH_UNUSED static long peak_kb(void)
{
    long kb = 0;
    char line[256];
    FILE *f = fopen("/proc/self/status", "r");
    if (!f) return 0;
    while (fgets(line, sizeof line, f))
        if (strncmp(line, "VmHWM:", 6) == 0) { kb = strtol(line + 6, NULL, 10); break; }
    fclose(f);
    return kb;
}
#endif
