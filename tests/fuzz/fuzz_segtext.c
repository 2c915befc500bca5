/* tests/fuzz/fuzz_segtext.c - libFuzzer target: the segment text reader.
 * Build and run with tests/fuzz/run.sh SECONDS. */
#include "fuzz_common.h"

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
