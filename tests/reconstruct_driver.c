/* tests/reconstruct_driver.c - psimp_reconstruct on a point cloud file with default options
 * (--no-classes: classes.no_classes), printing the figures that `polysimp reconstruct --stats`
 * prints for the same run: tests/test_cli.sh checks that the command line's stats lines (printed
 * from psimp_reconstruct's stage callback) say what the library reports.
 * usage: reconstruct_driver CLOUD [--no-classes]; prints
 * "planes=N rejected=N faces=N buildings=N valid_solids=N". */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdio.h>
#include <string.h>

int main(int argc, char **argv)
{
    psimp_pointcloud cloud;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh mesh;
    psimp_result r;
    if (argc < 2 || argc > 3 || (argc == 3 && strcmp(argv[2], "--no-classes") != 0)) {
        fprintf(stderr, "usage: reconstruct_driver CLOUD [--no-classes]\n");
        return 2;
    }
    o.classes.no_classes = argc == 3;
    if ((r = psimp_pointcloud_load(argv[1], NULL, &cloud, NULL)) != PSIMP_OK) {
        fprintf(stderr, "reconstruct_driver: %s: %s\n", argv[1], psimp_result_string(r));
        return 1;
    }
    r = psimp_reconstruct(&cloud, &o, &mesh, &rep);
    psimp_pointcloud_free(&cloud);
    if (r != PSIMP_OK) {
        fprintf(stderr, "reconstruct_driver: %s at %s\n", psimp_result_string(r), rep.failed_stage ? rep.failed_stage : "?");
        return 1;
    }
    printf("planes=%zu rejected=%zu faces=%zu buildings=%zu valid_solids=%zu\n", rep.planes, rep.planes_rejected,
           mesh.face_count, rep.lift.buildings, rep.lift.valid_solids);
    psimp_mesh_free(&mesh);
    return 0;
}
