/* bench_simplify.c - speed of psimp_simplify on kinetic partitions of building-like segments:
 * blocks of rectilinear footprints (rectangles, L and U shapes, random sizes and orientations)
 * with walls in 1 to 3 jittered collinear pieces (1 degree, 5 cm) and roof lines, sized to give
 * about 330, 1422, 2724 (the paper's three scenes, table 1) and 30,000 polygons; then the issue 17
 * targets: cities of about 2,200 and 22,000 polygons (at most 1.5 s for the larger, at most 12x the
 * time of the smaller, peak at most 2 KB per polygon) and a dense old town of over-detected noisy
 * lines of about 70,000 polygons (scene_segs_oldtown, like a real airborne tile: at least 30%
 * fewer polygons in at most 4 s); and jittered, split, over-detected outlines of cities of 12,
 * 50 and 200 buildings with the issue 17 orthogonality figures (run_noisy), then over twelve
 * seeds of each size (run_noisy_seeds: the mean and the worst).
 * Prints per scene: segments, polygons and lines before and after, outer rounds, gradient steps,
 * edges of the input (one gradient step is linear in them), the median time of 3 runs (wall
 * and CPU ms: the machine is shared) and the peak memory.
 *
 *   cc -std=c99 -O2 -I. -Itests bench/bench_simplify.c -o bench_simplify -lm && ./bench_simplify [N [RUNS [FIRST]]]
 * (scenes FIRST .. N-1 of the seven, default 0 .. 6; RUNS 1 to 3 runs each, default 3; the last
 * three run once whatever RUNS says: they take tens of seconds each)
 *   ./bench_simplify --dump FILE [N [FIRST]]
 * writes the simplified partitions of those scenes and of the three noisy cities to FILE (raw
 * bytes: counts, lines, vertices, half-edges, faces, segment lists and the stats), so that a
 * change meant to keep the output can be checked by `cmp` of the files of the two headers.
 * (polysimp.h with the kinetic and simplify sections). Never asserts. */
#define _POSIX_C_SOURCE 200809L
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "simplify_scenes.h"
#include "bench_util.h"
#include <stdio.h>
#include <time.h>

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

/* buildings from scene_segs_city (tests/simplify_scenes.h), or houses from scene_segs_oldtown */
static void run(int buildings, unsigned long long seed, int runs, int town)
{
    scene_segs g;
    psimp_partition p0;
    psimp_simplify_stats st;
    double t[3], c[3], tmp;
    int k, a, b;
    size_t tri = 0;
    psimp_diag dg;
    if (town) scene_segs_oldtown(buildings, seed, &g);
    else scene_segs_city(buildings, seed, &g);
    if (psimp_kinetic_partition(g.s, (size_t)g.n, NULL, &p0, NULL) != PSIMP_OK) {
        printf("buildings %d: kinetic partition failed\n", buildings);
        free(g.s);
        return;
    }
    if (psimp_partition_check(&p0, 1e-6, &dg) != PSIMP_OK) {
        printf("buildings %d segments %d: the kinetic partition (%lu polygons) fails psimp_partition_check (%s);"
               " psimp_simplify refuses it\n", buildings, g.n, (unsigned long)p0.face_count, dg.message);
        psimp_partition_free(&p0);
        free(g.s);
        return;
    }
    for (k = 0; k < runs; ++k) {
        psimp_partition p;
        psimp_result r;
        double t0;
        psimp_partition_copy(&p0, &p);
        t0 = now_ms();
        c[k] = (double)clock();
        r = psimp_simplify(&p, NULL, &st);
        t[k] = now_ms() - t0;
        c[k] = ((double)clock() - c[k]) * 1000.0 / CLOCKS_PER_SEC;
        if (r != PSIMP_OK) printf("  simplify: %s\n", psimp_result_string(r));
        psimp_partition_free(&p);
    }
    for (a = 0; a < runs; ++a)
        for (b = a + 1; b < runs; ++b)
        {
            if (t[b] < t[a]) { tmp = t[a]; t[a] = t[b]; t[b] = tmp; }
            if (c[b] < c[a]) { tmp = c[a]; c[a] = c[b]; c[b] = tmp; }
        }
    /* triplets of the input, the size of one gradient step */
    {
        size_t h;
        for (h = 0; h < p0.halfedge_count; ++h)
            if (p0.halfedges[h].twin == PSIMP_NONE || p0.halfedges[h].twin > h) ++tri;
    }
    printf("%s %5d segments %6d | polygons %6lu -> %6lu | lines %6lu -> %6lu | rounds %4d steps %6lu | "
           "edges %6lu | median %9.1f ms wall, %9.1f ms cpu | peak %ld kB\n"
           "      merges: lines %lu points %lu, halved line steps %lu, rounds whose first rebuild was invalid %d (undone %d)\n",
           town ? "houses   " : "buildings", buildings, g.n, (unsigned long)st.faces_in, (unsigned long)st.faces_out, (unsigned long)st.lines_in,
           (unsigned long)st.lines_out, st.iterations, (unsigned long)st.gradient_steps, (unsigned long)tri, t[runs / 2],
           c[runs / 2], peak_kb(), (unsigned long)st.line_merges, (unsigned long)st.point_merges, (unsigned long)st.rejected_lines,
           st.rejected_rounds, st.undone_rounds);
    printf("      polygons kept %.1f%%, peak %.0f bytes per input polygon\n",
           100.0 * (double)st.faces_out / (double)(st.faces_in ? st.faces_in : 1),
           1024.0 * (double)peak_kb() / (double)(st.faces_in ? st.faces_in : 1));
    fflush(stdout);
    psimp_partition_free(&p0);
    free(g.s);
}

/* --dump: the raw bytes of p and st after psimp_simplify, behind a header line. */
static void dump_partition(FILE *f, const char *name, const psimp_partition *p, psimp_result r, const psimp_simplify_stats *st)
{
    fprintf(f, "\n== %s r=%d\n", name, (int)r);
    fwrite(&p->frame, sizeof p->frame, 1, f);
    fwrite(p->box, sizeof p->box, 1, f);
    fwrite(&p->line_count, sizeof(size_t), 1, f); fwrite(&p->vertex_count, sizeof(size_t), 1, f);
    fwrite(&p->halfedge_count, sizeof(size_t), 1, f); fwrite(&p->face_count, sizeof(size_t), 1, f);
    fwrite(p->lines, sizeof *p->lines, p->line_count, f);
    fwrite(p->vertices, sizeof *p->vertices, p->vertex_count, f);
    fwrite(p->halfedges, sizeof *p->halfedges, p->halfedge_count, f);
    fwrite(p->faces, sizeof *p->faces, p->face_count, f);
    fwrite(p->line_segments, sizeof *p->line_segments, p->line_segment_count, f);
    fwrite(st, sizeof *st, 1, f);
}

static void dump_scene(FILE *f, const char *name, const scene_segs *g)
{
    psimp_partition p;
    psimp_simplify_stats st;
    psimp_result r;
    memset(&st, 0, sizeof st);
    if (psimp_kinetic_partition(g->s, (size_t)g->n, NULL, &p, NULL) != PSIMP_OK) {
        fprintf(f, "\n== %s: kinetic partition failed\n", name);
        return;
    }
    r = psimp_simplify(&p, NULL, &st);
    dump_partition(f, name, &p, r, &st);
    psimp_partition_free(&p);
}

/* Issue 17 item 2: jittered (1 degree, 3 cm), split and over-detected outlines of a city
 * (scene_segs_noisy_city) through the kinetic partition and psimp_simplify with default options
 * (what `polysimp partition` runs): the touching pairs within alpha_max of 90 degrees that are
 * exact (1e-4 degrees), the lines removed and the true outline length kept within 0.5 m
 * (targets: 95%, 40%, 95%). */
static void run_noisy(int buildings, unsigned long long seed)
{
    scene_segs g, truth;
    psimp_partition p;
    psimp_simplify_stats st;
    size_t lines_in, near, exact;
    double kept, total, t0, c0;
    scene_segs_noisy_city(buildings, seed, 1.0, 0.03, &g, &truth);
    if (psimp_kinetic_partition(g.s, (size_t)g.n, NULL, &p, NULL) != PSIMP_OK) {
        printf("noisy city %d: kinetic partition failed\n", buildings);
        free(g.s); free(truth.s);
        return;
    }
    lines_in = scene_inner_lines(&p);
    t0 = now_ms();
    c0 = (double)clock();
    if (psimp_simplify(&p, NULL, &st) != PSIMP_OK) printf("  simplify failed\n");
    t0 = now_ms() - t0;
    c0 = ((double)clock() - c0) * 1000.0 / CLOCKS_PER_SEC;
    near = psimp_partition_count_orthogonal(&p, 5.0);
    exact = psimp_partition_count_orthogonal(&p, 1e-4);
    scene_outline_kept(&p, &truth, 0.5, 5.0, &kept, &total);
    printf("noisy city %3d buildings %5d segments | right angles exact %5lu of %5lu (%.1f%%) | lines %5lu -> %5lu "
           "(%.1f%% fewer) | outline kept %.1f%% of %.0f m | %s | %.1f ms wall, %.1f ms cpu\n",
           buildings, g.n, (unsigned long)exact, (unsigned long)near, 100.0 * (double)exact / (double)(near ? near : 1),
           (unsigned long)lines_in, (unsigned long)scene_inner_lines(&p),
           100.0 * (1.0 - (double)scene_inner_lines(&p) / (double)(lines_in ? lines_in : 1)),
           100.0 * kept / (total > 0.0 ? total : 1.0), total,
           psimp_partition_check(&p, PSIMP_SIMPLIFY_TOLERANCE, NULL) == PSIMP_OK ? "valid" : "INVALID", t0, c0);
    fflush(stdout);
    psimp_partition_free(&p);
    free(g.s); free(truth.s);
}

/* The same figures over twelve cities of each size (seeds 1000 size index + 1 .. 11 and the one
 * above): the mean and the worst share of exact pairs, the fewest lines removed, the least
 * outline kept. */
static void run_noisy_seeds(int buildings, int index)
{
    double sum = 0.0, worst = 1.0, fewest = 1.0, least = 1.0, ms = 0.0;
    int s, runs = 0, invalid = 0;
    for (s = 0; s < 12; ++s) {
        scene_segs g, truth;
        psimp_partition p;
        size_t lines_in, lines_out, near, exact;
        double kept, total, fr, c0;
        unsigned long long seed = s == 0 ? (unsigned long long)(index + 1) : 1000ull * (unsigned long long)(index + 1) + (unsigned long long)s;
        scene_segs_noisy_city(buildings, seed, 1.0, 0.03, &g, &truth);
        if (psimp_kinetic_partition(g.s, (size_t)g.n, NULL, &p, NULL) != PSIMP_OK) {
            free(g.s); free(truth.s);
            continue;
        }
        lines_in = scene_inner_lines(&p);
        c0 = (double)clock();
        if (psimp_simplify(&p, NULL, NULL) != PSIMP_OK) invalid++;
        ms += ((double)clock() - c0) * 1000.0 / CLOCKS_PER_SEC;
        invalid += psimp_partition_check(&p, PSIMP_SIMPLIFY_TOLERANCE, NULL) != PSIMP_OK;
        lines_out = scene_inner_lines(&p);
        near = psimp_partition_count_orthogonal(&p, 5.0);
        exact = psimp_partition_count_orthogonal(&p, 1e-4);
        scene_outline_kept(&p, &truth, 0.5, 5.0, &kept, &total);
        fr = (double)exact / (double)(near ? near : 1);
        sum += fr;
        if (fr < worst) worst = fr;
        if (1.0 - (double)lines_out / (double)(lines_in ? lines_in : 1) < fewest)
            fewest = 1.0 - (double)lines_out / (double)(lines_in ? lines_in : 1);
        if (total > 0.0 && kept / total < least) least = kept / total;
        ++runs;
        psimp_partition_free(&p);
        free(g.s); free(truth.s);
    }
    printf("noisy cities of %3d buildings, %d seeds: right angles exact %.1f%% on average, %.1f%% at worst | "
           "lines at least %.1f%% fewer | outline kept at least %.1f%% | %d failed or invalid | %.0f ms cpu in all\n",
           buildings, runs, 100.0 * sum / (runs ? runs : 1), 100.0 * worst, 100.0 * fewest, 100.0 * least, invalid, ms);
    fflush(stdout);
}

int main(int argc, char **argv)
{
    static const int sizes[] = {20, 85, 160, 1750, 125, 1250, 3600}, towns[] = {0, 0, 0, 0, 0, 0, 1};
    int i, n = argc > 1 ? atoi(argv[1]) : 7, runs = argc > 2 ? atoi(argv[2]) : 3, first = argc > 3 ? atoi(argv[3]) : 0;
    if (argc > 2 && strcmp(argv[1], "--dump") == 0) {
        FILE *f = fopen(argv[2], "wb");
        char name[64];
        n = argc > 3 ? atoi(argv[3]) : 7;
        first = argc > 4 ? atoi(argv[4]) : 0;
        if (!f) { printf("cannot write %s\n", argv[2]); return 1; }
        for (i = first < 0 ? 0 : first; i < n && i < 7; ++i) {
            scene_segs g;
            if (towns[i]) scene_segs_oldtown(sizes[i], 100 + (unsigned long long)i, &g);
            else scene_segs_city(sizes[i], 100 + (unsigned long long)i, &g);
            sprintf(name, "scene %d (%s %d)", i, towns[i] ? "houses" : "buildings", sizes[i]);
            dump_scene(f, name, &g);
            free(g.s);
        }
        for (i = 0; i < 3; ++i) {
            static const int noisy[] = {12, 50, 200};
            scene_segs g, truth;
            scene_segs_noisy_city(noisy[i], 1 + (unsigned long long)i, 1.0, 0.03, &g, &truth);
            sprintf(name, "noisy city %d", noisy[i]);
            dump_scene(f, name, &g);
            free(g.s); free(truth.s);
        }
        fclose(f);
        return 0;
    }
    printf("bench_simplify: psimp_simplify with default options on kinetic partitions of building-like\n"
           "segments (tests/simplify_scenes.h); median of 3 runs; peak = VmHWM of the whole process\n");
    if (runs < 1 || runs > 3) runs = 3;
    if (first < 0 || first > 6) first = 0;
    for (i = first; i < n && i < 7; ++i) run(sizes[i], 100 + (unsigned long long)i, i >= 4 ? 1 : runs, towns[i]);
    if (first == 0) { /* the cities of tests/test_simplify.c, test_noisy_city_right_angles */
        run_noisy(12, 1);
        run_noisy(50, 2);
        run_noisy(200, 3);
        run_noisy_seeds(12, 0);
        run_noisy_seeds(50, 1);
        run_noisy_seeds(200, 2);
    }
    return 0;
}
