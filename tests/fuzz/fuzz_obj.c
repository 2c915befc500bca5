/* tests/fuzz/fuzz_obj.c - libFuzzer target: the OBJ reader, as a mesh and as a point cloud.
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
static void fuzz_same_cloud(psimp_result r1, const psimp_pointcloud *a, const char *path, const psimp_read_options *o)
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
    psimp_pointcloud c;
    psimp_mesh m;
    psimp_diag d;
    if (psimp_mesh_read_memory(data, size, PSIMP_FORMAT_OBJ, NULL, &m, &d) == PSIMP_OK) {
        size_t k;
        for (k = 0; k < m.face_offsets[m.face_count]; ++k) if (m.face_indices[k] >= m.vertex_count) abort();
        for (k = 0; k < m.face_count && m.face_group; ++k) if (m.face_group[k] >= m.group_count) abort();
    }
    psimp_mesh_free(&m);
    {
        psimp_result r = psimp_pointcloud_read_memory(data, size, PSIMP_FORMAT_OBJ, NULL, &c, &d);
        fuzz_same_cloud(r, &c, fuzz_file("psimp_fuzz_obj.obj", data, size), NULL);
        psimp_pointcloud_free(&c);
    }
    if (test_live_blocks != 0) abort(); /* every block freed, on success and on failure */
    return 0;
}
