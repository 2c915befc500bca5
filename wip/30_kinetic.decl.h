/* =========================================================================
 * >>kinetic   Kinetic partition of 2D segments (paper section 5)         [api]
 * =========================================================================
 * Every segment grows from both ends at its speed; an end stops at an intersection where it
 * arrives last (the other line already covers the point) unless it has crossings left; the box
 * stops everything. Input segments collinear after snapping to the 2^-40 grid (or within 2^-38 of
 * the scene radius) share one line; their overlapping pieces unite, disjoint pieces grow towards
 * each other and join. Decisions use the exact predicates of the exact section; times of
 * arrival are only an ordering key, computed once per (end, line) by one function, ties broken
 * by end index, so both lines of an intersection always agree on who came last. Snapping works
 * in a frame with a power-of-two scale, so dyadic world input (integers, halves) keeps its exact
 * collinearities and concurrencies. Lines parallel only up to snapping (within 2^-38 R over their
 * extent) are made exactly parallel. Exactly distinct vertices closer than 2^-36 R (segments that
 * are concurrent only in decimal) are contracted to one vertex; a cluster whose contraction would
 * create a 2-gon or make two lines meet twice is kept and retried at finer thresholds (down to
 * 2^-52 R), so only its float-degenerate core goes (tests/test_kinetic.c: 12,000 decimal stars). */

typedef struct psimp_kinetic_options {
    int crossings;                  /* K: crossings a growing end may make before it stops; default 0 */
    double crossing_time_threshold; /* paper's third rule, metres: a blocked end still crosses when
                                       the time (distance at unit speed) from the blocking point to
                                       its next intersection is below this; 0 = off (default) */
    double box_margin;              /* metres added around the bounding box of the segments;
                                       0 = default (5% of the box diagonal); a positive value is
                                       used as given, so a tiny one puts the outermost segments on
                                       the box, where the box sides absorb them; a flat box is
                                       widened by 1e-3 of its diagonal */
    const double *speeds;           /* per-segment speed factor (> 0), or NULL for all 1 */
    void *alloc_ctx;                /* passed to POLYSIMP_MALLOC/REALLOC/FREE */
    psimp_progress_fn progress;     /* may be NULL; stage "kinetic"; non-zero cancels */
    void *progress_user;
} psimp_kinetic_options;

/* Defaults: K = 0, third rule off, default margin, unit speeds, no progress. */
PSIMP_API psimp_kinetic_options psimp_kinetic_options_default(void);

/* Builds the kinetic partition (paper 5) of the box around the segments.
 * Returns PSIMP_OK, PSIMP_ERR_INVALID_ARGUMENT (NULL segments with count > 0, NULL out, negative
 * K, margin or threshold, speed <= 0 or not finite), PSIMP_ERR_NONFINITE (diag names the segment:
 * byte_offset = its index, line = index + 1, as in a one-segment-per-line file),
 * PSIMP_ERR_OUT_OF_MEMORY, PSIMP_ERR_TOO_LARGE (more than about 2^30 segments, or a scene too
 * small or too large for doubles, e.g. denormal extents) or PSIMP_ERR_CANCELLED; `out` is zeroed
 * on failure.
 * segments: world units (metres); segment_count may be 0 (the box alone, one face). Segments of
 * zero length after snapping are kept in out->segments but get no line (counted in
 * diag->skipped). Segments on a box side merge with it: kept in out->segments, listed under no
 * line, not counted. opt: may be NULL for defaults. diag: may be NULL. Vertices: line0/line1
 * are the most transverse pair of the lines through them.
 * out: lines 0..3 are the box sides (is_boundary = 1, no segments, zero fidelity); free it with
 * psimp_partition_free. Near O(n log n) on building-like input (uniform grid, lazy sweep). */
PSIMP_API psimp_result psimp_kinetic_partition(const psimp_segment2 *segments, size_t segment_count,
                                               const psimp_kinetic_options *opt, psimp_partition *out,
                                               psimp_diag *diag);
