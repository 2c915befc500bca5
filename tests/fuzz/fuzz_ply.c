/* tests/fuzz/fuzz_ply.c - libFuzzer target: the PLY reader, as a point cloud (with a label) and as a mesh.
 * Build and run with tests/fuzz/run.sh SECONDS. */
#include "fuzz_common.h"
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    psimp_pointcloud c;
    psimp_mesh m;
    psimp_diag d;
    psimp_read_options o = psimp_read_options_default();
    o.label_property = (size && (data[0] & 1)) ? "label" : NULL;
    psimp_result r = psimp_pointcloud_read_memory(data, size, PSIMP_FORMAT_PLY, &o, &c, &d);
    if (r == PSIMP_OK) {
        if (c.count && (c.xyz[0] != c.xyz[0])) abort(); /* NaN points must have been skipped */
    } else if (c.count || c.xyz) abort();
    fuzz_same_cloud(r, &c, fuzz_file("psimp_fuzz_ply.ply", data, size), &o);
    if (r == PSIMP_OK && size % 4 == 1) { /* what we read, we write and read back bit-exactly */
        psimp_pointcloud back;
        psimp_read_options ob = psimp_read_options_default();
        const char *path = "/dev/shm/psimp_fuzz_ply_back.ply";
        ob.label_property = c.labels ? "label" : NULL;
        if (psimp_pointcloud_save_ply(path, &c, NULL, (int)(size & 8), &d) != PSIMP_OK) path = "/tmp/psimp_fuzz_ply_back.ply";
        if (psimp_pointcloud_save_ply(path, &c, NULL, (int)(size & 8), &d) != PSIMP_OK) abort();
        if (psimp_pointcloud_load(path, &ob, &back, &d) != PSIMP_OK || back.count != c.count) abort();
        if (c.count && memcmp(back.xyz, c.xyz, 3 * c.count * sizeof(double)) != 0) abort();
        if (c.labels && memcmp(back.labels, c.labels, c.count * sizeof(int32_t)) != 0) abort();
        if ((c.normals != NULL) != (back.normals != NULL)) abort();
        psimp_pointcloud_free(&back);
    }
    psimp_pointcloud_free(&c);
    if (psimp_mesh_read_memory(data, size, PSIMP_FORMAT_PLY, NULL, &m, &d) == PSIMP_OK) {
        size_t k;
        for (k = 0; k < m.face_count; ++k) if (m.face_offsets[k] > m.face_offsets[k + 1]) abort();
        for (k = 0; k < m.face_offsets[m.face_count]; ++k) if (m.face_indices[k] >= m.vertex_count) abort();
    }
    psimp_mesh_free(&m);
    psimp_mesh_free(&m);
    if (test_live_blocks != 0) abort(); /* every block freed, on success and on failure */
    return 0;
}
