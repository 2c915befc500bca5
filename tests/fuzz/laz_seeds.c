/* tests/fuzz/laz_seeds.c - writes small LAZ seeds for fuzz_laz into DIR: cut from a real LAZ file
 * (point format 3: the first points of its first chunk as fixed and variable chunks, two chunks,
 * the table offset at the end of the file), and written by the test writer (point formats 0-5
 * with and without extra bytes, variable chunks; LAS 1.4 formats 6-10 in layered chunks), so that
 * every item is reached.
 * usage: laz_seeds LAZ DIR   (run by tests/fuzz/run.sh; needs -I with polysimp.h and tests/) */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "fuzz/io_samples.h"
#include "fuzz/laz_samples.h"

static void save(const char *dir, const char *name, const sb *b)
{
    char path[1024];
    FILE *f;
    snprintf(path, sizeof(path), "%s/%s", dir, name);
    f = fopen(path, "wb");
    if (!f) return;
    fwrite(b->p, 1, b->n, f);
    fclose(f);
}

int main(int argc, char **argv)
{
    sb in = {0, 0, 0}, two = {0, 0, 0};
    laz_layout L;
    unsigned char buf[65536];
    size_t got, k;
    static const size_t pts[3] = {1, 7, 40};
    FILE *f = argc > 2 ? fopen(argv[1], "rb") : NULL;
    if (!f) { fprintf(stderr, "usage: laz_seeds LAZ DIR\n"); return 1; }
    while ((got = fread(buf, 1, sizeof(buf), f)) > 0) sb_put(&in, buf, got);
    fclose(f);
    if (!laz_parse(in.p, in.n, &L)) { fprintf(stderr, "laz_seeds: %s is not a LAZ file it understands\n", argv[1]); return 1; }
    for (k = 0; k < 3; ++k) {
        size_t u = laz_prefix_bytes(in.p, in.n, pts[k]);
        uint64_t sz[2], ct[2];
        sb o = {0, 0, 0};
        char name[64];
        if (!u) return 1;
        sz[0] = sz[1] = u; ct[0] = ct[1] = pts[k];
        laz_rebuild(&o, in.p, &L, pts[k], L.chunk_size, in.p + L.first, u, 1, sz, ct, 0);
        snprintf(name, sizeof(name), "fixed_%d.laz", (int)pts[k]); save(argv[2], name, &o); o.n = 0;
        laz_rebuild(&o, in.p, &L, pts[k], 0xFFFFFFFFu, in.p + L.first, u, 1, sz, ct, (int)(k & 1));
        snprintf(name, sizeof(name), "variable_%d.laz", (int)pts[k]); save(argv[2], name, &o); o.n = 0;
        two.n = 0;
        sb_put(&two, in.p + L.first, u); sb_put(&two, in.p + L.first, u);
        laz_rebuild(&o, in.p, &L, 2 * pts[k], (uint32_t)pts[k], two.p, two.n, 2, sz, ct, k == 2);
        snprintf(name, sizeof(name), "two_chunks_%d.laz", (int)pts[k]); save(argv[2], name, &o);
        sb_free(&o);
    }
    for (k = 0; k < 6; ++k) {
        unsigned extra = k % 2 ? 3u : 0u;
        unsigned char *recs = laz_random_records((int)k, extra, 60, k + 1);
        sb o = {0, 0, 0};
        char name[64];
        if (!recs || !laz_write(&o, (int)k, extra, recs, 60, k < 3 ? 25u : 0xFFFFFFFFu, 20)) return 1;
        snprintf(name, sizeof(name), "written_f%d_e%u.laz", (int)k, extra);
        save(argv[2], name, &o);
        sb_free(&o);
        free(recs);
    }
    for (k = 6; k <= 10; ++k) { /* LAS 1.4 layered: small files, the inputs are at most 8 KiB */
        static const unsigned stills[5] = {0, 0x800, 0x5A5, 0xA5A, 0xFFF};
        unsigned extra = k % 2 ? 2u : 0u;
        unsigned char *recs = laz14_random_records((int)k, extra, 40, k + 1, stills[k - 6]);
        sb o = {0, 0, 0};
        char name[64];
        if (!recs || !laz_write14(&o, (int)k, extra, recs, 40, k < 8 ? 15u : 0xFFFFFFFFu, 12, 3 + (unsigned)(k & 1))) return 1;
        snprintf(name, sizeof(name), "written_f%d_e%u.laz", (int)k, extra);
        save(argv[2], name, &o);
        sb_free(&o);
        free(recs);
    }
    sb_free(&two);
    sb_free(&in);
    return 0;
}
