/* tests/soak.c - `make soak`: randomized pipelines for SOAK_SECONDS (default 600) of wall time.
 * Each run draws a generated scene (buildings of examples/psimp_synth.h, or an airborne scene
 * with terrain, trees, hedges and cars, with or without LAS classes, sometimes at UTM-sized
 * offsets) and options within sane ranges from its seed, then:
 *   - psimp_reconstruct, twice: both PSIMP_OK, bit-identical meshes (FNV-1a hash), the mesh
 *     passes psimp_mesh_check;
 *   - the stages alone (planes, segments, kinetic, simplify) on the same cloud: the kinetic and
 *     the simplified partitions pass psimp_partition_check, twice bit-identical.
 * Prints one line per failure with the seed and options, and a summary line; exits 1 on any
 * failure. Reproduce one run with `build/tests/soak --seed S` (-v prints every run).
 * Not part of `make test`: it runs for minutes. */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "soak_case.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static unsigned long long fnv(unsigned long long h, const void *data, size_t n)
{
    const unsigned char *p = (const unsigned char *)data;
    size_t i;
    for (i = 0; i < n; ++i) { h ^= p[i]; h *= 1099511628211ULL; }
    return h;
}
static unsigned long long mesh_hash(const psimp_mesh *m)
{
    unsigned long long h = 14695981039346656037ULL;
    size_t g;
    h = fnv(h, &m->vertex_count, sizeof m->vertex_count);
    h = fnv(h, &m->face_count, sizeof m->face_count);
    if (m->vertex_count) h = fnv(h, m->positions, 3 * m->vertex_count * sizeof(double));
    if (m->face_count) {
        h = fnv(h, m->face_offsets, (m->face_count + 1) * sizeof(psimp_index));
        h = fnv(h, m->face_indices, m->face_offsets[m->face_count] * sizeof(psimp_index));
        if (m->face_group) h = fnv(h, m->face_group, m->face_count * sizeof(psimp_index));
    }
    for (g = 0; g < m->group_count; ++g) {
        h = fnv(h, m->groups[g].name, strlen(m->groups[g].name));
        h = fnv(h, &m->groups[g].kind, sizeof(int));
        h = fnv(h, &m->groups[g].building, sizeof(psimp_index));
    }
    return h;
}
static unsigned long long partition_hash(const psimp_partition *p)
{
    unsigned long long h = 14695981039346656037ULL;
    size_t i;
    h = fnv(h, &p->line_count, sizeof p->line_count);
    h = fnv(h, &p->vertex_count, sizeof p->vertex_count);
    h = fnv(h, &p->face_count, sizeof p->face_count);
    for (i = 0; i < p->line_count; ++i) h = fnv(h, &p->lines[i].line, sizeof(psimp_line2));
    for (i = 0; i < p->vertex_count; ++i) {
        h = fnv(h, &p->vertices[i].x, sizeof(double));
        h = fnv(h, &p->vertices[i].y, sizeof(double));
    }
    for (i = 0; i < p->halfedge_count; ++i) {
        h = fnv(h, &p->halfedges[i].origin, sizeof(psimp_index));
        h = fnv(h, &p->halfedges[i].twin, sizeof(psimp_index));
    }
    return h;
}

static int failures;
static void fail(const soak_case *c, const char *what, psimp_result r)
{
    failures++;
    printf("FAIL seed %llu: %s (%s)\n  options: %s\n  reproduce: build/tests/soak --seed %llu\n", c->seed, what,
           psimp_result_string(r), c->text, c->seed);
    fflush(stdout);
}

/* The stages alone: partitions valid and reproducible. */
static void soak_stages(const soak_case *c, const psimp_pointcloud *cloud)
{
    unsigned long long h[2] = {0, 0};
    int pass;
    for (pass = 0; pass < 2; ++pass) {
        psimp_planes P;
        psimp_segment_set S;
        psimp_partition p;
        psimp_result r;
        memset(&S, 0, sizeof S);
        memset(&p, 0, sizeof p);
        if ((r = psimp_planes_detect(cloud, &c->o.planes, &P)) != PSIMP_OK) { fail(c, "planes", r); return; }
        if ((r = psimp_segments_extract(cloud, &P, NULL, &S)) != PSIMP_OK) { fail(c, "segments", r); goto next; }
        if ((r = psimp_kinetic_partition(S.segments, S.count, &c->o.kinetic, &p, NULL)) != PSIMP_OK) { fail(c, "kinetic", r); goto next; }
        if ((r = psimp_partition_check(&p, 0.0, NULL)) != PSIMP_OK) { fail(c, "kinetic partition check", r); goto next; }
        if (!c->o.no_simplify) {
            psimp_simplify_options so = c->o.simplify;
            so.epsilon = psimp_reconstruct_epsilon(&P, 0.0);
            r = psimp_simplify(&p, &so, NULL);
            if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_INTERNAL) { fail(c, "simplify", r); goto next; }
            if ((r = psimp_partition_check(&p, PSIMP_SIMPLIFY_TOLERANCE, NULL)) != PSIMP_OK) { fail(c, "simplified partition check", r); goto next; }
        }
        h[pass] = partition_hash(&p);
    next:
        psimp_partition_free(&p);
        psimp_segment_set_free(&S);
        psimp_planes_free(&P);
        if (r != PSIMP_OK && r != PSIMP_ERR_DEGENERATE && r != PSIMP_ERR_LIMIT) return;
    }
    if (h[0] != h[1]) fail(c, "the stages gave different partitions on the same input", PSIMP_OK);
}

static void soak_run(const soak_case *c, int verbose)
{
    synth_scene s;
    synth_city cs;
    psimp_pointcloud cloud;
    unsigned long long h[2] = {0, 0};
    int pass;
    if (soak_scene(c, &s, &cs, &cloud) != 0) {
        printf("seed %llu: the generator ran out of memory\n", c->seed);
        synth_free(&s);
        synth_city_free(&cs);
        return;
    }
    for (pass = 0; pass < 2; ++pass) {
        psimp_mesh m;
        psimp_reconstruct_report rep;
        psimp_result r = psimp_reconstruct(&cloud, &c->o, &m, &rep);
        if (r != PSIMP_OK) {
            char what[96];
            snprintf(what, sizeof what, "reconstruct at stage %s", rep.failed_stage ? rep.failed_stage : "?");
            fail(c, what, r);
            break;
        }
        h[pass] = mesh_hash(&m);
        if (pass == 0) {
            psimp_mesh_check_options co = psimp_mesh_check_options_default();
            psimp_mesh_check_report cr;
            r = psimp_mesh_check(&m, &co, &cr);
            if (r != PSIMP_OK) fail(c, "mesh check", r);
            else if (!cr.valid) {
                char what[256];
                const psimp_mesh_problem *q = &cr.problems[0];
                snprintf(what, sizeof what, "mesh of %zu faces has %zu problems (first of kind %d, face %u of %s, value %g)",
                         cr.faces, cr.problem_count, q->kind, (unsigned)q->face,
                         m.face_group && q->face < m.face_count ? m.groups[m.face_group[q->face]].name : "?", q->value);
                fail(c, what, PSIMP_OK);
                if (verbose && q->face < m.face_count) {
                    psimp_index k;
                    for (k = m.face_offsets[q->face]; k < m.face_offsets[q->face + 1]; ++k) {
                        const double *v = m.positions + 3 * (size_t)m.face_indices[k];
                        printf("    vertex %u: %.9f %.9f %.9f\n", (unsigned)m.face_indices[k], v[0], v[1], v[2]);
                    }
                }
            }
            if (verbose)
                printf("seed %llu: %zu points, %zu faces, %zu buildings; %s\n", c->seed, cloud.count, m.face_count,
                       rep.lift.buildings, c->text);
        }
        psimp_mesh_free(&m);
    }
    if (h[0] != h[1]) fail(c, "two runs gave different meshes", PSIMP_OK);
    soak_stages(c, &cloud);
    synth_free(&s);
    synth_city_free(&cs);
}

int main(int argc, char **argv)
{
    double seconds = 600.0;
    unsigned long long seed = 0, one = 0;
    int have_one = 0, verbose = 0, i;
    long runs = 0;
    time_t t0 = time(NULL);
    const char *env = getenv("SOAK_SECONDS");
    if (env && atof(env) > 0) seconds = atof(env);
    env = getenv("SOAK_SEED");
    seed = env ? strtoull(env, NULL, 10) : (unsigned long long)t0;
    for (i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--seed") == 0 && i + 1 < argc) { one = strtoull(argv[++i], NULL, 10); have_one = 1; }
        else if (strcmp(argv[i], "--seconds") == 0 && i + 1 < argc) seconds = atof(argv[++i]);
        else if (strcmp(argv[i], "--first") == 0 && i + 1 < argc) seed = strtoull(argv[++i], NULL, 10);
        else if (strcmp(argv[i], "-v") == 0) verbose = 1;
        else { fprintf(stderr, "usage: soak [--seconds S] [--first SEED] [--seed SEED] [-v]\n"); return 2; }
    }
    if (have_one) {
        soak_case c;
        soak_draw(one, &c);
        printf("seed %llu: %s\n", one, c.text);
        soak_run(&c, 1);
        printf("soak: 1 run, %d failures\n", failures);
        return failures ? 1 : 0;
    }
    printf("soak: seeds from %llu for %.0f s\n", seed, seconds);
    fflush(stdout);
    while (difftime(time(NULL), t0) < seconds) {
        soak_case c;
        soak_draw(seed + (unsigned long long)runs, &c);
        soak_run(&c, verbose);
        runs++;
    }
    printf("soak: %ld runs (seeds %llu to %llu), %d failures, %.0f s\n", runs, seed,
           seed + (unsigned long long)(runs ? runs - 1 : 0), failures, difftime(time(NULL), t0));
    return failures ? 1 : 0;
}
