/* bench/bench_real.c - psimp_reconstruct with default options on the real files of the shared
 * data directory, measured as the issues state their targets (examples/psimp_eval.h): building /
 * ground RMS distance to the mesh, building points within 0.1 m, roof area without points,
 * buildings and valid solids, face counts. Files that are absent are skipped; never asserts.
 *
 *   bench_real [--data DIR] [--each]   every file of DIR (default ../shared/data, else
 *                                 ../../shared/data): ahn3_delft_2.las, autzen_trim.las,
 *                                 building.ply, and a summary of ahn_buildings/0.ply .. 49.ply
 *                                 (--each: also one line per building file)
 *   bench_real CLOUD MESH.obj     evaluates a given mesh against a given cloud (any reader format)
 *
 * Columns: points, faces (roof/wall/ground), buildings, valid solids, faces per building, RMS of
 * the building class and the share of it within 0.1 m, RMS of the ground class, RMS of all points,
 * roof area farther than 2 m in x, y from every point (% of the roof area), reconstruction and
 * evaluation times (processor time, ms). "-" marks an empty class (a cloud without classification has only "all"). */
#define _POSIX_C_SOURCE 199309L
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "bench_util.h"
#include "psimp_eval.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>


static int file_exists(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return 0;
    fclose(f);
    return 1;
}

static void print_header(void)
{
    printf("%-18s %8s %6s %15s %5s %5s %6s %7s %6s %7s %7s %6s %9s %7s\n", "file", "points", "faces",
           "roof/wall/gnd", "bldgs", "valid", "f/bldg", "bRMS", "b<=0.1", "gRMS", "allRMS", "bare%",
           "rec_ms", "eval_ms");
}

static void fmt_rms(char *buf, size_t n, const psimp_eval_distances *d)
{
    if (d->count) snprintf(buf, n, "%.3f", d->rms);
    else snprintf(buf, n, "-");
}

static void print_row(const char *name, const psimp_eval_report *r, double rec_ms, double eval_ms)
{
    char b[32], g[32], a[32], w[32], kinds[48], rec[32];
    fmt_rms(b, sizeof b, &r->building);
    fmt_rms(g, sizeof g, &r->ground);
    fmt_rms(a, sizeof a, &r->all);
    if (r->building.count) snprintf(w, sizeof w, "%.1f%%", 100.0 * r->building.within_fraction);
    else snprintf(w, sizeof w, "-");
    snprintf(kinds, sizeof kinds, "%lu/%lu/%lu", (unsigned long)r->roof_faces, (unsigned long)r->wall_faces,
             (unsigned long)r->ground_faces);
    if (rec_ms >= 0.0) snprintf(rec, sizeof rec, "%.0f", rec_ms);
    else snprintf(rec, sizeof rec, "-");
    printf("%-18s %8lu %6lu %15s %5lu %5lu %6.1f %7s %6s %7s %7s %6.2f %9s %7.0f\n", name,
           (unsigned long)r->all.count, (unsigned long)r->faces, kinds, (unsigned long)r->buildings,
           (unsigned long)r->valid_solids, r->faces_per_building, b, w, g, a, 100.0 * r->roof_uncovered_fraction,
           rec, eval_ms);
    fflush(stdout);
}

/* Reconstructs and evaluates one file; returns 1 on success (the report and times filled).
 * metres_per_unit != 1: the reconstruction runs on the file's units as given, and the cloud and
 * mesh are then scaled to metres for a second evaluation into *rep_m (thresholds are metres). */
static int run_file_units(const char *path, double metres_per_unit, psimp_eval_report *rep, psimp_eval_report *rep_m,
                          double *rec_ms, double *eval_ms)
{
    psimp_pointcloud cloud;
    psimp_mesh mesh;
    psimp_diag d;
    psimp_reconstruct_report rr;
    psimp_result r;
    double t0;
    memset(&cloud, 0, sizeof cloud);
    memset(&mesh, 0, sizeof mesh);
    memset(&d, 0, sizeof d);
    if ((r = psimp_pointcloud_load(path, NULL, &cloud, &d)) != PSIMP_OK) {
        printf("%s: cannot read: %s (%s)\n", path, psimp_result_string(r), d.message);
        return 0;
    }
    t0 = bench_cpu_ms();
    r = psimp_reconstruct(&cloud, NULL, &mesh, &rr);
    *rec_ms = bench_cpu_ms() - t0;
    if (r != PSIMP_OK) {
        printf("%s: reconstruction failed in %s: %s\n", path, rr.failed_stage ? rr.failed_stage : "?",
               psimp_result_string(r));
        psimp_pointcloud_free(&cloud);
        return 0;
    }
    t0 = bench_cpu_ms();
    r = psimp_eval_mesh(&cloud, &mesh, NULL, rep);
    *eval_ms = bench_cpu_ms() - t0;
    if (r == PSIMP_OK && rep_m && metres_per_unit != 1.0) {
        size_t i;
        for (i = 0; i < 3 * cloud.count; ++i) cloud.xyz[i] *= metres_per_unit;
        for (i = 0; i < 3 * mesh.vertex_count; ++i) mesh.positions[i] *= metres_per_unit;
        r = psimp_eval_mesh(&cloud, &mesh, NULL, rep_m);
    }
    psimp_mesh_free(&mesh);
    psimp_pointcloud_free(&cloud);
    if (r != PSIMP_OK) { printf("%s: evaluation failed: %s\n", path, psimp_result_string(r)); return 0; }
    return 1;
}

static int run_file(const char *path, psimp_eval_report *rep, double *rec_ms, double *eval_ms)
{
    return run_file_units(path, 1.0, rep, NULL, rec_ms, eval_ms);
}

static void print_details(const psimp_eval_report *r)
{
    printf("points %lu (classified %d): building %lu, ground %lu\n", (unsigned long)r->all.count, r->classified,
           (unsigned long)r->building.count, (unsigned long)r->ground.count);
    if (r->building.count)
        printf("building: RMS %.4f m, mean %.4f m, max %.3f m, within 0.1 m %.2f%%\n", r->building.rms,
               r->building.mean, r->building.max, 100.0 * r->building.within_fraction);
    if (r->ground.count)
        printf("ground:   RMS %.4f m, mean %.4f m, max %.3f m, within 0.1 m %.2f%%\n", r->ground.rms,
               r->ground.mean, r->ground.max, 100.0 * r->ground.within_fraction);
    printf("all:      RMS %.4f m, mean %.4f m, max %.3f m, within 0.1 m %.2f%%\n", r->all.rms, r->all.mean,
           r->all.max, 100.0 * r->all.within_fraction);
    printf("roof area %.1f m^2, farther than 2 m from every point %.1f m^2 (%.2f%%)\n", r->roof_area,
           r->roof_area_uncovered, 100.0 * r->roof_uncovered_fraction);
    printf("faces %lu: roof %lu, wall %lu, ground %lu, other %lu; building faces %lu\n", (unsigned long)r->faces,
           (unsigned long)r->roof_faces, (unsigned long)r->wall_faces, (unsigned long)r->ground_faces,
           (unsigned long)r->other_faces, (unsigned long)r->building_faces);
    printf("buildings %lu, valid solids %lu, faces per building %.1f, roof faces per building %.1f\n",
           (unsigned long)r->buildings, (unsigned long)r->valid_solids, r->faces_per_building,
           r->roof_faces_per_building);
    printf("groups named only (kind and building from the name): %lu\n", (unsigned long)r->groups_from_names);
    printf("whole-mesh check (require_closed): shells %lu closed %lu inverted %lu; boundary edges %lu, "
           "non-manifold %lu, orientation %lu, non-planar %lu (max %.4f m), degenerate %lu, self-intersecting %lu\n",
           (unsigned long)r->check.shells, (unsigned long)r->check.closed_shells,
           (unsigned long)r->check.inverted_shells, (unsigned long)r->check.boundary_edges,
           (unsigned long)r->check.nonmanifold_edges, (unsigned long)r->check.orientation_errors,
           (unsigned long)r->check.nonplanar_faces, r->check.max_planarity_error,
           (unsigned long)r->check.degenerate_faces, (unsigned long)r->check.self_intersecting_faces);
}

static int eval_pair(const char *cloud_path, const char *mesh_path)
{
    psimp_pointcloud cloud;
    psimp_mesh mesh;
    psimp_diag d;
    psimp_eval_report rep;
    psimp_eval_options o = psimp_eval_options_default();
    psimp_result r;
    double t0, ms;
    memset(&cloud, 0, sizeof cloud);
    memset(&mesh, 0, sizeof mesh);
    memset(&d, 0, sizeof d);
    if ((r = psimp_pointcloud_load(cloud_path, NULL, &cloud, &d)) != PSIMP_OK) {
        fprintf(stderr, "%s: %s (%s)\n", cloud_path, psimp_result_string(r), d.message);
        return 1;
    }
    if ((r = psimp_mesh_load(mesh_path, NULL, &mesh, &d)) != PSIMP_OK) {
        fprintf(stderr, "%s: %s (%s)\n", mesh_path, psimp_result_string(r), d.message);
        psimp_pointcloud_free(&cloud);
        return 1;
    }
    o.whole_mesh_check = 1;
    t0 = bench_cpu_ms();
    r = psimp_eval_mesh(&cloud, &mesh, &o, &rep);
    ms = bench_cpu_ms() - t0;
    if (r == PSIMP_OK) {
        print_header();
        print_row(mesh_path, &rep, -1.0, ms);
        print_details(&rep);
    } else {
        fprintf(stderr, "evaluation failed: %s\n", psimp_result_string(r));
    }
    psimp_mesh_free(&mesh);
    psimp_pointcloud_free(&cloud);
    return r == PSIMP_OK ? 0 : 1;
}

static void run_buildings(const char *dir, int each)
{
    char path[1024];
    int i, files = 0, ok = 0;
    size_t buildings = 0, valid = 0, with_valid = 0, faces = 0, with_building = 0;
    double rms = 0.0, rms_b = 0.0, bare = 0.0, rec = 0.0, ev = 0.0;
    for (i = 0; i < 50; ++i) {
        psimp_eval_report rep;
        double rec_ms = 0.0, eval_ms = 0.0;
        snprintf(path, sizeof path, "%s/ahn_buildings/%d.ply", dir, i);
        if (!file_exists(path)) continue;
        files++;
        if (!run_file(path, &rep, &rec_ms, &eval_ms)) continue;
        if (each) {
            char name[32];
            snprintf(name, sizeof name, "ahn_buildings/%d", i);
            print_row(name, &rep, rec_ms, eval_ms);
        }
        ok++;
        buildings += rep.buildings;
        valid += rep.valid_solids;
        with_valid += rep.valid_solids > 0;
        faces += rep.faces;
        rms += rep.all.rms;
        if (rep.buildings) { with_building++; rms_b += rep.all.rms; }
        bare += rep.roof_uncovered_fraction;
        rec += rec_ms;
        ev += eval_ms;
    }
    if (!files) { printf("ahn_buildings: absent, skipped\n"); return; }
    printf("ahn_buildings: %d files, %d reconstructed; buildings %lu (files with one: %lu), valid solids %lu "
           "(files with one: %lu), faces %lu; mean RMS (all points) %.3f m, over the files with a building "
           "%.3f m; mean bare roof %.2f%%; reconstruction %.0f ms, evaluation %.0f ms in all\n",
           files, ok, (unsigned long)buildings, (unsigned long)with_building, (unsigned long)valid,
           (unsigned long)with_valid, (unsigned long)faces, ok ? rms / ok : 0.0,
           with_building ? rms_b / (double)with_building : 0.0, ok ? 100.0 * bare / ok : 0.0, rec, ev);
}

int main(int argc, char **argv)
{
    static const char *const files[3] = {"ahn3_delft_2.las", "autzen_trim.las", "building.ply"};
    /* Autzen's coordinates are international feet (its GeoTIFF ProjLinearUnitsGeoKey is 9002) */
    static const double metres_per_unit[3] = {1.0, 0.3048, 1.0};
    const char *dir = NULL;
    char path[1024];
    int i, each = 0;
    if (argc == 3 && argv[1][0] != '-') return eval_pair(argv[1], argv[2]);
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--data") && i + 1 < argc) dir = argv[++i];
        else if (!strcmp(argv[i], "--each")) each = 1;
        else {
            fprintf(stderr, "usage: bench_real [--data DIR] [--each] | bench_real CLOUD MESH\n");
            return 2;
        }
    }
    if (!dir) {
        dir = "../shared/data";
        snprintf(path, sizeof path, "%s/README.md", dir);
        if (!file_exists(path)) dir = "../../shared/data";
    }
    printf("data: %s (default options; distances in the file's units, point to the nearest face)\n", dir);
    print_header();
    for (i = 0; i < 3; ++i) {
        psimp_eval_report rep, rep_m;
        double rec_ms = 0.0, eval_ms = 0.0;
        snprintf(path, sizeof path, "%s/%s", dir, files[i]);
        if (!file_exists(path)) { printf("%-18s absent, skipped\n", files[i]); continue; }
        if (!run_file_units(path, metres_per_unit[i], &rep, &rep_m, &rec_ms, &eval_ms)) continue;
        print_row(files[i], &rep, rec_ms, eval_ms);
        if (metres_per_unit[i] != 1.0) {
            char name[64];
            snprintf(name, sizeof name, "  (in metres)");
            print_row(name, &rep_m, -1.0, 0.0);
        }
    }
    run_buildings(dir, each);
    return 0;
}
