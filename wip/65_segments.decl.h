/* =========================================================================
 * >>segments   3D line segments and their projection to 2D (paper 4)      [api]
 * =========================================================================
 * From the detected planes: segments on the intersection lines of adjacent non-parallel planes
 * (split where the support of both regions has gaps), the traces of vertical planes (facades),
 * and the outlines of every non-vertical region (needed for airborne data, where walls are
 * barely sampled and a flat roof is parallel to the ground), plus user footprints. Every
 * segment is 2D (world xy) and keeps its provenance, its planes and a facade likelihood for the
 * lift's p_e (paper 7). Over-detection is preferred to missing segments (paper 4), but outlines
 * where a region meets the data extent are dropped, and (beyond the paper, see the impl banner)
 * directions of one building are regularized and near-collinear duplicates merged. */

enum { PSIMP_SEGMENT_INTERSECTION = 0, PSIMP_SEGMENT_FACADE = 1, PSIMP_SEGMENT_BOUNDARY = 2, PSIMP_SEGMENT_FOOTPRINT = 3 };

typedef struct psimp_segment_set {
    size_t count;
    psimp_segment2 *segments;   /* world xy, metres */
    int *provenance;            /* PSIMP_SEGMENT_* */
    double *facade_likelihood;  /* [0, 1], for the lift's p_e */
    psimp_index *planes;        /* 2 per segment: the planes it came from, or PSIMP_NONE */
    void *alloc_ctx;
} psimp_segment_set;

typedef struct psimp_segment_options {
    double support_distance;    /* metres: region points this close to an intersection line support
                                   it; 0 = 3 spacing */
    double gap;                 /* metres: longer support gaps split a segment; 0 = 4 spacing */
    double min_length;          /* metres: shorter segments are dropped; 0 = 4 spacing */
    double parallel_angle;      /* degrees: planes closer to parallel are not intersected; 0 = 8 */
    double boundary_cell;       /* metres: occupancy cell of region outlines; 0 = 1.5 spacing */
    double boundary_tolerance;  /* metres: outline simplification tolerance; 0 = 2 cells */
    double step_height;         /* metres: height jump that makes an outline a facade; 0 = 1 */
    double spacing;             /* metres; 0 = the spacing recorded by psimp_planes_detect (when
                                   that is 0 too: sqrt(xy box area / points), else 0.1) */
    int no_boundaries;          /* 1: skip region outlines (0 = extract them) */
    int no_regularize;          /* 1: keep directions and duplicates as detected (0 = snap
                                   near-parallel/orthogonal directions of one building to a common
                                   orientation, then merge near-collinear overlapping segments) */
    double snap_angle;          /* degrees: directions this close (modulo 90) are snapped; 0 = 8 */
    size_t min_outline_points;  /* regions with fewer points give no outline; 0 = 32 (about
                                   (2 min_length)^2 / 2 of area at the default lengths) */
    const psimp_segment2 *footprints; /* may be NULL: appended with provenance FOOTPRINT */
    size_t footprint_count;
    void *alloc_ctx;
    psimp_progress_fn progress; /* may be NULL; stage "segments" */
    void *progress_user;
} psimp_segment_options;

/* Defaults: every length 0 (derived from the point spacing), boundaries on, no footprints. */
PSIMP_API psimp_segment_options psimp_segment_options_default(void);
/* Extracts 2D segments from the cloud and its planes (from psimp_planes_detect on the same
 * cloud: planes->point_count must equal cloud->count). opt may be NULL for defaults.
 * Order: intersections (in adjacency order), facades (plane order), outlines (plane order), with
 * merged ones in the place of the first, then footprints (never regularized or merged). Facade likelihood: facades 1, intersections with a vertical plane 0.9, other
 * intersections (ridges, hips) 0.1, outlines 0.2..0.9 from the height jump across them,
 * footprints 1. Returns PSIMP_OK (also with no segments), PSIMP_ERR_INVALID_ARGUMENT,
 * PSIMP_ERR_NONFINITE, PSIMP_ERR_OUT_OF_MEMORY, PSIMP_ERR_TOO_LARGE or PSIMP_ERR_CANCELLED, with
 * `out` zeroed on failure. Free with psimp_segment_set_free. About 10 bytes a point. */
PSIMP_API psimp_result psimp_segments_extract(const psimp_pointcloud *cloud, const psimp_planes *planes,
                                              const psimp_segment_options *opt, psimp_segment_set *out);
/* Frees the set; accepts a zeroed set and may be called twice. */
PSIMP_API void psimp_segment_set_free(psimp_segment_set *s);
