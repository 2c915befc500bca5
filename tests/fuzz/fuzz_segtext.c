/* tests/fuzz/fuzz_segtext.c - libFuzzer target: the segment text reader.
 * Build and run with tests/fuzz/run.sh SECONDS. */
#include "test.h"
#define PSIMP__IO_CHUNK ((size_t)64) /* tiny refills: the file reader must agree with memory */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdint.h>
#include <stdio.h>

/* Writes the input to a scratch file, for the differential file-versus-memory check; in /dev/shm
 * when there is one (a file in /tmp costs ~0.3 ms per run here, a tmpfs one ~0.03 ms). */
static const char *fuzz_file(const char *name, const uint8_t *data, size_t size)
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
    snprintf(path, sizeof(path), "%s/%s", dir, name);
    name = path;
    f = fopen(name, "wb");
    if (!f) return NULL;
    if (size && fwrite(data, 1, size, f) != size) { fclose(f); return NULL; }
    return fclose(f) == 0 ? name : NULL;
}
/* Same result and same points from memory and from the file. */
PSIMP__MAYBE_UNUSED static void fuzz_same_cloud(psimp_result r1, const psimp_pointcloud *a, const char *path, const psimp_read_options *o)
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

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    psimp_segment2 *s;
    size_t n, k;
    psimp_diag d;
    psimp_result r = psimp_segments_parse_text((const char *)data, size, NULL, &s, &n, &d);
    const char *path = fuzz_file("psimp_fuzz_seg.txt", data, size);
    if (r == PSIMP_OK) {
        for (k = 0; k < n; ++k)
            if (s[k].x0 - s[k].x0 != 0 || s[k].y0 - s[k].y0 != 0 || s[k].x1 - s[k].x1 != 0 || s[k].y1 - s[k].y1 != 0) abort();
    } else if (s || n || !d.line) abort();
    if (path) { /* the file reader agrees */
        psimp_segment2 *s2;
        size_t n2;
        psimp_diag d2;
        if (psimp_segments_load_text(path, NULL, &s2, &n2, &d2) != r || n2 != n || d2.line != d.line) abort();
        if (n && memcmp(s, s2, n * sizeof(*s)) != 0) abort();
        psimp_segments_free_array(NULL, s2, n2);
    }
    psimp_segments_free_array(NULL, s, n);
    if (test_live_blocks != 0) abort(); /* every block freed, on success and on failure */
    return 0;
}
