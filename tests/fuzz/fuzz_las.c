/* tests/fuzz/fuzz_las.c - libFuzzer target: the LAS reader (with class dropping when the first byte is odd).
 * Build and run with tests/fuzz/run.sh SECONDS. */
#include "fuzz_common.h"
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    psimp_pointcloud c;
    psimp_diag d;
    psimp_read_options o = psimp_read_options_default();
    if (size > 300 && (data[300] & 1)) { psimp_read_options_drop_las_class(&o, 2); psimp_read_options_drop_las_class(&o, 200); }
    psimp_result r = psimp_pointcloud_read_memory(data, size, PSIMP_FORMAT_LAS, &o, &c, &d);
    if (r == PSIMP_OK) {
        size_t k;
        for (k = 0; k < c.count; ++k) if (c.classification[k] == 2 && (o.las_drop_classes[0] & 4u)) abort();
    }
    fuzz_same_cloud(r, &c, fuzz_file("psimp_fuzz_las.las", data, size), &o);
    psimp_pointcloud_free(&c);
    if (test_live_blocks != 0) abort(); /* every block freed, on success and on failure */
    return 0;
}
