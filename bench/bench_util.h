/* bench/bench_util.h - what the benches share: peak resident memory of this process. */
#ifndef PSIMP_BENCH_UTIL_H
#define PSIMP_BENCH_UTIL_H
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* VmHWM of /proc/self/status in KiB, 0 where it is not available. */
static long peak_kb(void)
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
