/* tests/fuzz/fuzz_obj.c - libFuzzer target: the OBJ reader, as a mesh and as a point cloud.
 * Build and run with tests/fuzz/run.sh SECONDS. */
#include "fuzz_common.h"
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
