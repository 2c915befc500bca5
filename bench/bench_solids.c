/* bench/bench_solids.c - how many buildings of psimp_reconstruct come out as valid solids: per
 * input, the buildings, the building shells the checker finds valid (closed, 2-manifold,
 * outward, planar and simple faces; psimp_mesh_check with require_closed) and the problem
 * counts by kind. Inputs are the files given, or by default the real data under ../shared/data
 * (or ../../shared/data, for a work tree one level deeper; absent files are skipped) and a few
 * generated scenes.
 *
 *   bench_solids [FILE...] [--scenes N]     (N generated scenes, seeds 1..N; default 4)
 *
 * Never asserts; the last line sums every input. */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct bench_sum { size_t inputs, buildings, valid, problems[9]; } bench_sum;

static void bench_run(const char *name, const psimp_pointcloud *cloud, bench_sum *sum, int verbose)
{
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh mesh;
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    psimp_mesh_check_report cr;
    psimp_result r;
    size_t k, faces;
    r = psimp_reconstruct(cloud, &o, &mesh, &rep);
    if (r != PSIMP_OK) { printf("%-28s reconstruct failed: %s\n", name, psimp_result_string(r)); return; }
    co.require_closed = 1;
    faces = mesh.face_count;
    { /* the building faces only: the ground cells are an open surface, not counted */
        size_t f, j, n = 0, ni = 0;
        for (f = 0; f < mesh.face_count; ++f) {
            if (mesh.groups[mesh.face_group[f]].building == PSIMP_NONE) continue;
            for (j = mesh.face_offsets[f]; j < mesh.face_offsets[f + 1]; ++j) mesh.face_indices[ni++] = mesh.face_indices[j];
            mesh.face_group[n] = mesh.face_group[f];
            mesh.face_offsets[++n] = (psimp_index)ni;
        }
        mesh.face_offsets[0] = 0;
        mesh.face_count = n;
    }
    r = psimp_mesh_check(&mesh, &co, &cr);
    mesh.face_count = faces; /* the arrays keep their sizes */
    if (r != PSIMP_OK) { printf("%-28s check failed: %s\n", name, psimp_result_string(r)); psimp_mesh_free(&mesh); return; }
    sum->inputs++;
    sum->buildings += rep.lift.buildings;
    sum->valid += cr.valid_shells;
    sum->problems[PSIMP_MESH_PROBLEM_INDEX] += cr.index_errors;
    sum->problems[PSIMP_MESH_PROBLEM_DEGENERATE] += cr.degenerate_faces;
    sum->problems[PSIMP_MESH_PROBLEM_NONPLANAR] += cr.nonplanar_faces;
    sum->problems[PSIMP_MESH_PROBLEM_SELF_INTERSECTION] += cr.self_intersecting_faces;
    sum->problems[PSIMP_MESH_PROBLEM_ORIENTATION] += cr.orientation_errors;
    sum->problems[PSIMP_MESH_PROBLEM_BOUNDARY] += cr.boundary_edges;
    sum->problems[PSIMP_MESH_PROBLEM_NONMANIFOLD] += cr.nonmanifold_edges;
    sum->problems[PSIMP_MESH_PROBLEM_INVERTED] += cr.inverted_shells;
    if (verbose) {
        printf("%-28s points=%zu faces=%zu buildings=%zu valid_solids=%zu degenerate=%zu nonplanar=%zu "
               "selfint=%zu orient=%zu boundary=%zu nonmanifold=%zu inverted=%zu maxplanar=%.4f\n",
               name, cloud->count, mesh.face_count, rep.lift.buildings, cr.valid_shells, cr.degenerate_faces,
               cr.nonplanar_faces, cr.self_intersecting_faces, cr.orientation_errors, cr.boundary_edges,
               cr.nonmanifold_edges, cr.inverted_shells, cr.max_planarity_error);
        for (k = 0; k < cr.problem_count && k < PSIMP_MESH_MAX_PROBLEMS && k < 3; ++k)
            printf("    problem kind=%d face=%lu v=%lu,%lu value=%g\n", cr.problems[k].kind,
                   (unsigned long)cr.problems[k].face, (unsigned long)cr.problems[k].v0,
                   (unsigned long)cr.problems[k].v1, cr.problems[k].value);
    }
    psimp_mesh_free(&mesh);
}

static void bench_file(const char *path, bench_sum *sum, int verbose)
{
    psimp_pointcloud c;
    psimp_diag d;
    FILE *f = fopen(path, "rb");
    if (!f) return; /* absent: skipped */
    fclose(f);
    memset(&d, 0, sizeof d);
    if (psimp_pointcloud_load(path, NULL, &c, &d) != PSIMP_OK) { printf("%-28s unreadable\n", path); return; }
    bench_run(strrchr(path, '/') ? strrchr(path, '/') + 1 : path, &c, sum, verbose);
    psimp_pointcloud_free(&c);
}

static void bench_print(const char *name, const bench_sum *s)
{
    printf("%-28s inputs=%zu buildings=%zu valid_solids=%zu degenerate=%zu nonplanar=%zu selfint=%zu orient=%zu "
           "boundary=%zu nonmanifold=%zu inverted=%zu\n", name, s->inputs, s->buildings, s->valid,
           s->problems[PSIMP_MESH_PROBLEM_DEGENERATE], s->problems[PSIMP_MESH_PROBLEM_NONPLANAR],
           s->problems[PSIMP_MESH_PROBLEM_SELF_INTERSECTION], s->problems[PSIMP_MESH_PROBLEM_ORIENTATION],
           s->problems[PSIMP_MESH_PROBLEM_BOUNDARY], s->problems[PSIMP_MESH_PROBLEM_NONMANIFOLD],
           s->problems[PSIMP_MESH_PROBLEM_INVERTED]);
}

int main(int argc, char **argv)
{
    static const char *const real[] = {"building.ply", "ahn3_delft_2.las", "autzen_trim.las"};
    const char *dir = "../shared/data";
    FILE *probe;
    bench_sum total, part;
    int i, files = 0, scenes = 4;
    char path[256];
    memset(&total, 0, sizeof total);
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--scenes") && i + 1 < argc) scenes = atoi(argv[++i]);
        else { bench_file(argv[i], &total, 1); files++; }
    }
    if ((probe = fopen("../shared/data/README.md", "rb")) != NULL) fclose(probe);
    else dir = "../../shared/data";
    if (!files) {
        for (i = 0; i < 3; ++i) {
            sprintf(path, "%s/%s", dir, real[i]);
            bench_file(path, &total, 1);
        }
        memset(&part, 0, sizeof part);
        for (i = 0; i < 50; ++i) {
            sprintf(path, "%s/ahn_buildings/%d.ply", dir, i);
            bench_file(path, &part, 0);
        }
        if (part.inputs) bench_print("ahn_buildings/*.ply", &part);
        total.inputs += part.inputs; total.buildings += part.buildings; total.valid += part.valid;
        for (i = 0; i < 9; ++i) total.problems[i] += part.problems[i];
    }
    for (i = 1; i <= scenes; ++i) {
        synth_options so = synth_options_default();
        synth_scene s;
        psimp_pointcloud c;
        so.seed = (unsigned long long)i;
        so.building_count = 6;
        if (synth_make(&so, &s) != 0) { printf("scene %d: out of memory\n", i); continue; }
        c = synth_cloud(&s);
        sprintf(path, "scene seed=%d", i);
        bench_run(path, &c, &total, 1);
        synth_free(&s);
    }
    bench_print("total", &total);
    return 0;
}
