/* tests/fuzz/fuzz_geojson.c - libFuzzer target: the JSON reader and the GeoJSON footprints on it,
 * from memory and from a file. Build and run with tests/fuzz/run.sh SECONDS geojson. */
#include "fuzz_common.h"
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    psimp_footprints fp, fb;
    psimp_diag d;
    size_t f, p, k, i;
    const char *path;
    psimp_result r = psimp_footprints_parse((const char *)data, size, NULL, &fp, &d);
    if (r != PSIMP_OK) {
        if (fp.feature_count || fp.points || fp.ids || fp.text) abort(); /* zeroed on failure */
        if (!d.message[0] || d.message[sizeof d.message - 1]) abort();
        if (r == PSIMP_ERR_PARSE && (d.line == 0 || d.byte_offset > size)) abort(); /* where it went wrong */
    } else {
        if (fp.feature_offsets[0] || fp.polygon_offsets[0] || fp.ring_offsets[0]) abort();
        if (fp.feature_offsets[fp.feature_count] != fp.polygon_count || fp.polygon_offsets[fp.polygon_count] != fp.ring_count ||
            fp.ring_offsets[fp.ring_count] != fp.point_count) abort();
        for (f = 0; f < fp.feature_count; ++f) {
            if (fp.feature_offsets[f + 1] <= fp.feature_offsets[f] || !fp.ids[f] || !fp.ids[f][0]) abort();
            if (fp.properties[f] && fp.properties[f][0] != '{') abort();
            for (i = 0; i < f && fp.feature_count <= 300; ++i) /* ids unique */
                if (strcmp(fp.ids[i], fp.ids[f]) == 0) abort();
        }
        for (p = 0; p < fp.polygon_count; ++p)
            if (fp.polygon_offsets[p + 1] <= fp.polygon_offsets[p]) abort();
        for (k = 0; k < fp.ring_count; ++k)
            if (fp.ring_offsets[k + 1] < fp.ring_offsets[k] + 3) abort();
        for (i = 0; i < fp.point_count; ++i)
            if (fp.points[i].x - fp.points[i].x != 0.0 || fp.points[i].y - fp.points[i].y != 0.0) abort();
    }
    path = fuzz_file("psimp_fuzz.geojson", data, size);
    if (path) { /* the file reader agrees with memory */
        psimp_result r2 = psimp_footprints_load(path, NULL, &fb, &d);
        if (r2 != r) abort();
        if (r == PSIMP_OK) {
            if (fb.point_count != fp.point_count || fb.feature_count != fp.feature_count || fb.text_size != fp.text_size) abort();
            if (fp.point_count && memcmp(fb.points, fp.points, fp.point_count * sizeof(psimp_vec2)) != 0) abort();
            if (fp.text_size && memcmp(fb.text, fp.text, fp.text_size) != 0) abort();
        }
        psimp_footprints_free(&fb);
    }
    psimp_footprints_free(&fp);
    psimp_footprints_free(&fp);
    if (test_live_blocks != 0) abort(); /* every block freed, on success and on failure */
    return 0;
}
