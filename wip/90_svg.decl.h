/* =========================================================================
 * >>svg   SVG pictures of partitions and meshes (paper figures 1, 6, 7)    [api]
 * =========================================================================
 * Pictures go out through a write callback, so they work without stdio; the *_save wrappers
 * write files. A partition picture shows faces in soft colours (a greedy colouring over the twin
 * adjacency, so neighbours differ) or white->red by a per-face value (figure 7), dark thin edges,
 * optionally the input segments in red, a title, a counts line and the two histograms of figures
 * 1 and 6: deviation from 90 degrees of the pairs of lines meeting at a vertex, and edge lengths.
 * A mesh picture is an orthographic view from above at an angle, painted far to near (stable
 * sort), flat Lambert shading, colours by surface kind. Numbers are written by our own
 * fixed-point formatter (2 decimals of a pixel): no printf, no locale, identical bytes each run.
 * Coordinates given to the *_at / text functions are SVG pixels, y downwards. */

/* Output callback: write `size` bytes of `data`; return 0 on success, non-zero on failure (the
 * writer then stops and reports PSIMP_ERR_IO). Other sections may reuse this type. */
typedef int (*psimp_write_fn)(void *user, const void *data, size_t size);

/* Deviation from 90 degrees below which a pair of lines counts as orthogonal (paper figure 7). */
#define PSIMP_ORTHOGONAL_DEGREES 1e-4

typedef struct psimp_svg_options {
    double width_px;           /* picture width in pixels; 0 means 800 */
    int draw_segments;         /* overlay the partition's input segments in red */
    int draw_histograms;       /* the angle and edge-length histograms under the drawing */
    int draw_counts;           /* a line "lines N  vertices N  edges N  faces N  orthogonal N/N" */
    const char *title;         /* UTF-8 line written above the drawing (escaped); may be NULL */
    const double *face_values; /* face_count values in [0, 1] coloured white -> red (figure 7),
                                  or NULL for the pastel palette; NaN is drawn grey */
    int angle_bins;            /* bins over |deviation from 90| in [0, 90] degrees; 0 means 18 */
    int length_bins;           /* bins over [0, longest edge] metres; 0 means 20 */
    double azimuth_degrees;    /* mesh: the viewer stands in this direction, counter-clockwise
                                  from +x; 0 is a valid value (east), the defaults function
                                  gives -60 (south-south-east of the scene) */
    double elevation_degrees;  /* mesh: above the horizon, 90 = straight down; 0 means 35 */
    int draw_backfaces;        /* mesh: 0 culls faces turned away from the viewer */
    double stroke_px;          /* edge width in pixels; 0 means 0.6 */
    void *alloc_ctx;           /* passed to POLYSIMP_MALLOC/REALLOC/FREE */
    psimp_progress_fn progress; /* may be NULL; called once (stage "svg") before anything is
                                   written; non-zero cancels with PSIMP_ERR_CANCELLED */
    void *progress_user;
} psimp_svg_options;

/* Defaults: 800 px wide, histograms and counts on, segments off, azimuth -60, elevation 35. */
PSIMP_API psimp_svg_options psimp_svg_options_default(void);

/* What psimp_partition_histograms counted. Lengths in world units (metres). */
typedef struct psimp_partition_stats {
    size_t line_count, vertex_count, edge_count, face_count;
    size_t pair_count;          /* unordered pairs of distinct lines meeting at a vertex, box
                                   sides (is_boundary) left out; two lines meet at most once */
    size_t orthogonal_count;    /* pairs within PSIMP_ORTHOGONAL_DEGREES of 90 degrees: the same
                                   test and count as psimp_partition_count_orthogonal */
    double angle_range_degrees; /* the angle bins cover [0, this] */
    double length_range;        /* the length bins cover [0, this] metres */
    double length_min, length_max; /* over the edges; 0 when there is none */
} psimp_partition_stats;

/* Histograms of paper figures 1 and 6. angle_bins[i] counts the pairs of distinct lines meeting
 * at a vertex (neither a box side) whose deviation |90 - angle| falls in [i, i + 1) * range /
 * n_angle degrees; length_bins[i] counts edges (twin pairs once) by world length likewise over
 * [0, length_range].
 * Values at or past the range go to the last bin, so the bins sum to pair_count and edge_count.
 * angle_range_degrees: 0 means 90. length_range: metres, 0 means the longest edge.
 * Either array may be NULL when its count is 0. out may be NULL. alloc_ctx: allocator context.
 * Returns PSIMP_OK, PSIMP_ERR_INVALID_ARGUMENT (bad index in p), PSIMP_ERR_NONFINITE or
 * PSIMP_ERR_OUT_OF_MEMORY; on failure the bins and `out` are zeroed. O(H + sum of k^2) for
 * k lines through a vertex. */
PSIMP_API psimp_result psimp_partition_histograms(const psimp_partition *p,
                                                  size_t *angle_bins, size_t n_angle, double angle_range_degrees,
                                                  size_t *length_bins, size_t n_length, double length_range,
                                                  void *alloc_ctx, psimp_partition_stats *out);

/* One-call pictures: the whole SVG document through `write`. opt may be NULL for defaults.
 * Returns PSIMP_OK, PSIMP_ERR_IO when `write` failed, or the error of the drawing. */
PSIMP_API psimp_result psimp_svg_partition(const psimp_partition *p, const psimp_svg_options *opt,
                                           psimp_write_fn write, void *user);
/* The mesh seen from above at an angle (opt->azimuth_degrees, opt->elevation_degrees). With the
 * default culling only the faces turned towards the viewer are drawn (3 of a cube's 6). */
PSIMP_API psimp_result psimp_svg_mesh(const psimp_mesh *mesh, const psimp_svg_options *opt,
                                      psimp_write_fn write, void *user);

/* ---- composing several pictures into one SVG (e.g. the grid of paper figure 7) ----
 *     psimp_svg_writer w;
 *     psimp_svg_begin(&w, write, user, 1200, 900);
 *     psimp_svg_partition_at(&w, &p, 0, 0, 400, 300, &opt);   ... more panels ...
 *     psimp_svg_text(&w, 10, 890, 14, "lambda_1 = 0.1");
 *     r = psimp_svg_end(&w);          -- PSIMP_OK or the first write error
 * The writer needs no allocation and nothing to free. */
typedef struct psimp_svg_writer {
    psimp_write_fn write;
    void *user;
    psimp_result status;        /* first write error; after one, nothing more is written */
    size_t used;                /* bytes waiting in buf */
    char buf[1024];
} psimp_svg_writer;

/* Starts a document of width_px x height_px pixels on a white background. */
PSIMP_API psimp_result psimp_svg_begin(psimp_svg_writer *w, psimp_write_fn write, void *user,
                                       double width_px, double height_px);
/* Draws the partition picture (title, drawing, counts, histograms as opt asks) into the
 * rectangle (x, y, width, height), keeping the drawing's aspect ratio. On an error other than
 * PSIMP_ERR_IO nothing is written and the writer stays usable. opt->width_px is ignored. */
PSIMP_API psimp_result psimp_svg_partition_at(psimp_svg_writer *w, const psimp_partition *p,
                                              double x, double y, double width, double height,
                                              const psimp_svg_options *opt);
/* Draws the mesh picture into the rectangle, as psimp_svg_partition_at does. */
PSIMP_API psimp_result psimp_svg_mesh_at(psimp_svg_writer *w, const psimp_mesh *mesh,
                                         double x, double y, double width, double height,
                                         const psimp_svg_options *opt);
/* Writes one line of text (escaped for XML) with its baseline starting at (x, y); size_px
 * 0 means 12. */
PSIMP_API psimp_result psimp_svg_text(psimp_svg_writer *w, double x, double y, double size_px, const char *text);
/* Closes the document and flushes. Returns PSIMP_OK or the first write error (PSIMP_ERR_IO);
 * every writer call returns PSIMP_ERR_INVALID_ARGUMENT on a writer psimp_svg_begin refused. */
PSIMP_API psimp_result psimp_svg_end(psimp_svg_writer *w);
/* The height in pixels that psimp_svg_partition / psimp_svg_mesh give a picture width_px wide
 * (0 means opt->width_px); handy to lay out a grid. Returns 0 for a NULL or malformed input. */
PSIMP_API double psimp_svg_partition_height(const psimp_partition *p, const psimp_svg_options *opt, double width_px);
PSIMP_API double psimp_svg_mesh_height(const psimp_mesh *mesh, const psimp_svg_options *opt, double width_px);

#ifndef POLYSIMP_NO_STDIO
/* psimp_svg_partition / psimp_svg_mesh into the file at `path` (overwritten; path first, like
 * the other *_save functions). opt may be NULL. PSIMP_ERR_IO when it cannot be opened, written
 * or closed (a partial file may remain). */
PSIMP_API psimp_result psimp_svg_partition_save(const char *path, const psimp_partition *p, const psimp_svg_options *opt);
PSIMP_API psimp_result psimp_svg_mesh_save(const char *path, const psimp_mesh *mesh, const psimp_svg_options *opt);
#endif
