/* fig7_grid.c - the paper's figure 7: one noisy building partition simplified over a grid of
 * lambda1 (rows, growing downwards) and lambda2 (columns, growing to the right), written as one
 * SVG with the counts (lines, polygons, orthogonal pairs within 1e-4 degrees) under each panel.
 * The building is the L- and U-shaped footprint of the tests (rotated 20 degrees, walls in two
 * jittered pieces, roof lines), jittered by up to 1 degree and 5 cm; its kinetic partition is
 * simplified in place with psimp_simplify for every (lambda1, lambda2).
 *
 *   cc -std=c99 -O2 -I. -Itests examples/fig7_grid.c -o fig7_grid -lm && ./fig7_grid fig7.svg
 * (polysimp.h with the kinetic, simplify and svg sections; tests/simplify_scenes.h makes the
 * segments). Prints one line per panel; exits 1 with the error message on failure. */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "simplify_scenes.h"
#include <stdio.h>

static int write_file(void *user, const void *data, size_t size)
{
    return fwrite(data, 1, size, (FILE *)user) == size ? 0 : 1;
}

int main(int argc, char **argv)
{
    static const double l1[] = {0.0, 0.2, 0.6, 1.5};
    static const double l2[] = {0.0, 5.0, 20.0, 60.0};
    const char *path = argc > 1 ? argv[1] : "fig7.svg";
    const double panel_w = 300.0, panel_h = 230.0, text_h = 34.0, left = 90.0, top = 52.0;
    scene_segs g;
    psimp_partition base;
    psimp_svg_writer w;
    psimp_svg_options so = psimp_svg_options_default();
    psimp_result r;
    FILE *f;
    int i, j;
    char line[160];
    memset(&g, 0, sizeof(g));
    scene_rng = 7;
    scene_segs_lu(&g, 1.0, 0.05);
    r = psimp_kinetic_partition(g.s, (size_t)g.n, NULL, &base, NULL);
    if (r != PSIMP_OK) { fprintf(stderr, "fig7_grid: kinetic: %s\n", psimp_result_string(r)); return 1; }
    f = fopen(path, "wb");
    if (!f) { fprintf(stderr, "fig7_grid: cannot write %s\n", path); return 1; }
    so.draw_counts = 0;
    so.draw_histograms = 0;
    so.draw_segments = 0;
    psimp_svg_begin(&w, write_file, f, left + 4 * panel_w, top + 4 * (panel_h + text_h));
    psimp_svg_text(&w, left, 20, 16, "polysimp: lambda1 (rows, metres) x lambda2 (columns, m^2), figure 7");
    for (j = 0; j < 4; ++j) {
        snprintf(line, sizeof(line), "lambda2 = %g", l2[j]);
        psimp_svg_text(&w, left + j * panel_w + 10, top - 4, 13, line);
    }
    for (i = 0; i < 4; ++i) {
        snprintf(line, sizeof(line), "lambda1 = %g", l1[i]);
        psimp_svg_text(&w, 4, top + i * (panel_h + text_h) + panel_h / 2, 13, line);
        for (j = 0; j < 4; ++j) {
            psimp_partition p;
            psimp_simplify_options o = psimp_simplify_options_default();
            psimp_simplify_stats st;
            double x = left + j * panel_w, y = top + i * (panel_h + text_h);
            size_t orth;
            if ((r = psimp_partition_copy(&base, &p)) != PSIMP_OK) break;
            o.lambda1 = l1[i];
            o.lambda2 = l2[j];
            if ((r = psimp_simplify(&p, &o, &st)) != PSIMP_OK) { psimp_partition_free(&p); break; }
            orth = psimp_partition_count_orthogonal(&p, 1e-4);
            psimp_svg_partition_at(&w, &p, x + 4, y, panel_w - 8, panel_h, &so);
            snprintf(line, sizeof(line), "lines %lu  polygons %lu  orthos %lu", (unsigned long)(p.line_count - 4),
                     (unsigned long)p.face_count, (unsigned long)orth);
            psimp_svg_text(&w, x + 10, y + panel_h + 18, 12, line);
            printf("lambda1 %-4g lambda2 %-4g: %s (rounds %d, %lu polygons in)\n", l1[i], l2[j], line, st.iterations,
                   (unsigned long)st.faces_in);
            psimp_partition_free(&p);
        }
        if (r != PSIMP_OK) break;
    }
    if (r == PSIMP_OK) r = psimp_svg_end(&w);
    else psimp_svg_end(&w);
    if (fclose(f) != 0 && r == PSIMP_OK) r = PSIMP_ERR_IO;
    psimp_partition_free(&base);
    free(g.s);
    if (r != PSIMP_OK) { fprintf(stderr, "fig7_grid: %s\n", psimp_result_string(r)); return 1; }
    printf("wrote %s\n", path);
    return 0;
}
