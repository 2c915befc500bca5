/* =========================================================================
 * >>pipeline   psimp_reconstruct: the whole pipeline in one call (paper 3) [api]
 * =========================================================================
 * Point cloud -> planes (>>cloud) -> 2D segments (>>segments) -> kinetic partition (>>kinetic)
 * -> simplification (>>simplify, optional) -> lift (>>lift) -> mesh. Each stage stays callable
 * on its own; psimp_lift_from_detection is the glue between the detection results and the lift
 * for callers that run the stages one by one (the command line does, to time them). The library
 * has no clock: the report holds counts only. */

typedef struct psimp_reconstruct_options {
    psimp_plane_options planes;
    psimp_segment_options segments;
    psimp_kinetic_options kinetic;
    int no_simplify;                  /* 1: skip the simplification (default 0: simplify) */
    psimp_simplify_options simplify;
    psimp_lift_options lift;
    void *alloc_ctx;                  /* used by every stage (replaces the sub-options' own) */
    psimp_progress_fn progress;       /* may be NULL; given to every stage that has none; the stage
                                         names are "normals", "planes", "segments", "kinetic",
                                         "simplify", "graphcut", "lift". Non-zero cancels. */
    void *progress_user;
} psimp_reconstruct_options;
/* Every sub-option at its own default, simplification on. */
PSIMP_API psimp_reconstruct_options psimp_reconstruct_options_default(void);

typedef struct psimp_reconstruct_report {
    size_t points, planes, unassigned_points;     /* unassigned: points in no plane */
    size_t segments;
    size_t kinetic_lines, kinetic_vertices, kinetic_edges, kinetic_polygons;
    int simplified;                               /* 1 when the simplification ran */
    psimp_simplify_stats simplify;                /* zero when it did not */
    size_t lines_out, vertices_out, edges_out, polygons_out; /* the partition that was lifted */
    size_t orthogonal_pairs;                      /* psimp_partition_count_orthogonal(p, 1e-4) of it */
    psimp_lift_report lift;
    size_t faces;                                 /* of the output mesh */
    const char *failed_stage;                     /* static stage name on error, else NULL */
    psimp_result simplify_result;                 /* a failed simplification (not for lack of
                                                     memory or a cancel) does not stop the run:
                                                     the partition it left is lifted; its code */
} psimp_reconstruct_report;

/* Runs the whole pipeline on `cloud` (world coordinates, metres; the mesh keeps them).
 * Returns PSIMP_OK or the first failing stage's error (report->failed_stage names it; `out` is
 * zeroed). opt and report may be NULL. Free the mesh with psimp_mesh_free. */
PSIMP_API psimp_result psimp_reconstruct(const psimp_pointcloud *cloud, const psimp_reconstruct_options *opt,
                                         psimp_mesh *out, psimp_reconstruct_report *report);

/* The lift of `partition` from detection results: planes and point labels from `planes`, the
 * facade likelihood p_e of each partition segment from `segments` (the set the partition was
 * built from, in the same order; may be NULL). opt and report may be NULL. */
PSIMP_API psimp_result psimp_lift_from_detection(const psimp_pointcloud *cloud, const psimp_planes *planes,
                                                 const psimp_segment_set *segments,
                                                 const psimp_partition *partition,
                                                 const psimp_lift_options *opt, psimp_mesh *out,
                                                 psimp_lift_report *report);

/* The kinetic box margin (metres) that makes the box around `segments` cover the xy extent of
 * `cloud` (segments stop short of the scan border, whose outlines are dropped): `margin` itself
 * when positive (the user's choice), else 0 (the kinetic default) when the default 5% of the
 * diagonal already covers it, else the largest shortfall plus 1% of the diagonal plus 0.1. */
PSIMP_API double psimp_reconstruct_box_margin(const psimp_pointcloud *cloud, const psimp_segment_set *segments,
                                              double margin);
