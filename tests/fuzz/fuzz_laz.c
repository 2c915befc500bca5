/* tests/fuzz/fuzz_laz.c - libFuzzer target: the LAZ reader (seeds: small LAZ files cut from
 * tests/data/autzen_trim.laz by laz_seeds.c; class dropping when byte 300 is odd).
 * Build and run with tests/fuzz/run.sh SECONDS laz. */
#include "fuzz_common.h"
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    psimp_pointcloud c;
    psimp_diag d;
    psimp_read_options o = psimp_read_options_default();
    psimp_result r;
    if (size > 300 && (data[300] & 1)) psimp_read_options_drop_las_class(&o, 2);
    r = psimp_pointcloud_read_memory(data, size, PSIMP_FORMAT_LAS, &o, &c, &d); /* as the .laz file below */
    if (r != PSIMP_OK && (c.count || c.xyz || !d.message[0])) abort(); /* zeroed output, a message */
    if (r == PSIMP_OK && c.count && (!c.classification || !c.returns)) abort();
    fuzz_same_cloud(r, &c, fuzz_file("psimp_fuzz_laz.laz", data, size), &o);
    psimp_pointcloud_free(&c);
    if (test_live_blocks != 0) abort(); /* every block freed, on success and on failure */
    return 0;
}
