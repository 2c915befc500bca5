/* tests/build_all_sections.h - calls one function from every section of polysimp.h, so that a
 * translation unit that compiles and links this proves every section was instantiated (a
 * misspelled implementation macro would otherwise compile silently). Returns the number of
 * failed expectations. Included by the build, link, static and C++ tests. */
#include <string.h>
#include <math.h>

static int build_all_sections(void)
{
    int bad = 0;
    psimp_vec2 a, b, c;
    psimp_segment2 seg[2], *parsed = NULL;
    size_t parsed_count = 0;
    psimp_partition part;
    psimp_simplify_options so;
    psimp_mesh mesh;
    psimp_mesh_check_report rep;
    double unary[4] = {0.0, 1.0, 1.0, 0.0};
    psimp_index nodes[2] = {0, 1}, labels[2] = {0, 1};
    psimp_graphcut_problem gp;
    memset(&part, 0, sizeof part);
    memset(&gp, 0, sizeof gp);
    /* >>core, >>geom2, >>exact */
    bad += strcmp(psimp_result_string(PSIMP_OK), "success") != 0;
    a.x = 0; a.y = 0; b.x = 1; b.y = 0; c.x = 0; c.y = 1;
    bad += fabs(psimp_line2_join(a, b).b - 1.0) > 1e-15;
    bad += psimp_orient2d(a, b, c) <= 0;
    /* >>io */
    bad += psimp_segments_parse_text("0 0 10 10\n0 10 10 0\n", 20, NULL, &parsed, &parsed_count, NULL) != PSIMP_OK;
    bad += parsed_count != 2;
    psimp_segments_free_array(NULL, parsed, parsed_count);
    /* >>kinetic, >>partition, >>simplify */
    seg[0].x0 = 0; seg[0].y0 = 0; seg[0].x1 = 10; seg[0].y1 = 10;
    seg[1].x0 = 0; seg[1].y0 = 10; seg[1].x1 = 10; seg[1].y1 = 0;
    bad += psimp_kinetic_partition(seg, 2, NULL, &part, NULL) != PSIMP_OK;
    bad += part.face_count != 4; /* the two diagonals reach the box: four triangles */
    bad += psimp_partition_check(&part, 0, NULL) != PSIMP_OK;
    so = psimp_simplify_options_default();
    bad += psimp_simplify(&part, &so, NULL) != PSIMP_OK;
    bad += psimp_partition_check(&part, 1e-6, NULL) != PSIMP_OK;
    /* >>svg, >>mesh */
    bad += psimp_svg_options_default().width_px <= 0;
    bad += psimp_partition_to_mesh(&part, 0.0, &mesh) != PSIMP_OK;
    bad += psimp_mesh_check(&mesh, NULL, &rep) != PSIMP_OK;
    psimp_mesh_free(&mesh);
    psimp_partition_free(&part);
    /* >>cloud, >>segments, >>lift, >>pipeline: option defaults are derived, never negative */
    bad += psimp_plane_options_default().alloc_ctx != NULL;
    bad += psimp_segment_options_default().alloc_ctx != NULL;
    bad += psimp_lift_options_default().alloc_ctx != NULL;
    (void)psimp_reconstruct_options_default();
    /* >>terrain */
    bad += psimp_ground_options_default().max_window != 0.0;
    psimp_terrain_free(NULL);
    /* >>graphcut: a two-node Potts problem whose optimum pays the edge */
    gp.node_count = 2; gp.label_count = 2; gp.edge_count = 1;
    gp.unary_dense = unary; gp.edge_nodes = nodes;
    bad += fabs(psimp_graphcut_energy(&gp, labels) - 1.0) > 1e-12;
    return bad;
}
