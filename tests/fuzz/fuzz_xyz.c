/* tests/fuzz/fuzz_xyz.c - libFuzzer target: the XYZ reader and format sniffing (AUTO).
 * Build and run with tests/fuzz/run.sh SECONDS. */
#include "fuzz_common.h"
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    psimp_pointcloud c;
    psimp_diag d;
    {
        psimp_result r = psimp_pointcloud_read_memory(data, size, PSIMP_FORMAT_XYZ, NULL, &c, &d);
        fuzz_same_cloud(r, &c, fuzz_file("psimp_fuzz_xyz.xyz", data, size), NULL);
        psimp_pointcloud_free(&c);
    }
    if (psimp_pointcloud_read_memory(data, size, PSIMP_FORMAT_AUTO, NULL, &c, &d) == PSIMP_OK) psimp_pointcloud_free(&c);
    if (test_live_blocks != 0) abort(); /* every block freed, on success and on failure */
    return 0;
}
