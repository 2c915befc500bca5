/* tests/fuzz/fuzz_common.h - what every libFuzzer target shares: the counting allocator of the
 * tests, tiny file refills, the library, and the differential file-versus-memory check. */
#ifndef PSIMP_FUZZ_COMMON_H
#define PSIMP_FUZZ_COMMON_H
#if defined(__GNUC__) || defined(__clang__)
#define FUZZ_UNUSED __attribute__((unused))
#else
#define FUZZ_UNUSED
#endif
#include "test.h"
#define PSIMP__IO_CHUNK ((size_t)64) /* tiny refills: the file reader must agree with memory */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdint.h>
#include <stdio.h>
#include <unistd.h> /* getpid: the harness is POSIX-only, the library is not */

/* Writes the input to a scratch file, for the differential file-versus-memory check; in /dev/shm
 * when there is one (a file in /tmp costs ~0.3 ms per run here, a tmpfs one ~0.03 ms). */
FUZZ_UNUSED static const char *fuzz_file(const char *name, const uint8_t *data, size_t size)
{
    static char path[256];
    static const char *dir = NULL;
    FILE *f;
    if (size % 4 != 1) return NULL; /* one input in four: file I/O costs more than parsing */
    if (!dir) {
        f = fopen("/dev/shm/psimp_fuzz_probe", "wb");
        dir = f ? "/dev/shm" : "/tmp";
        if (f) { fclose(f); remove("/dev/shm/psimp_fuzz_probe"); }
    }
    /* per process: two fuzzers of one target running at once must not share the scratch file */
    snprintf(path, sizeof(path), "%s/%ld_%s", dir, (long)getpid(), name);
    name = path;
    f = fopen(name, "wb");
    if (!f) return NULL;
    if (size && fwrite(data, 1, size, f) != size) { fclose(f); return NULL; }
    return fclose(f) == 0 ? name : NULL;
}
/* Same result and same points from memory and from the file. */
FUZZ_UNUSED static void fuzz_same_cloud(psimp_result r1, const psimp_pointcloud *a, const char *path, const psimp_read_options *o)
{
    psimp_pointcloud b;
    psimp_diag d;
    psimp_result r2;
    if (!path) return;
    r2 = psimp_pointcloud_load(path, o, &b, &d);
    if (r1 != r2) abort();
    if (r1 == PSIMP_OK && (a->count != b.count || (a->count && memcmp(a->xyz, b.xyz, 3 * a->count * sizeof(double)) != 0)))
        abort();
    psimp_pointcloud_free(&b);
}

#endif
