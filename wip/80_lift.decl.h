/* =========================================================================
 * >>lift   Labelling cells with planes, the 2.5D mesh (paper section 7)    [api]
 * =========================================================================
 * Each cell of a partition gets one label, a non-vertical plane or the ground, by
 * alpha-expansion (>>graphcut) on E = sum_cells D (eq. 14) + mu sum_edges V (eq. 15); the cells
 * are then lifted onto their planes. Points are binned to cells once through a uniform grid of
 * face ids; a cell's candidates are the planes with inliers in it or in an adjacent cell, plus
 * the ground. Decisions where the paper is silent or reads wrong:
 * - p_e (eq. 15) is the prior that the edge lies on a facade, and a height jump there must be
 *   CHEAP: the weight used is max(1 - p_e, facade_floor), not p_e (with p_e the printed formula
 *   would make jumps along facades the most expensive of all and smooth buildings away).
 * - Cells without points cost 0 for every candidate: the smoothness term alone decides.
 * - The height difference in eq. 15 is capped (2 epsilon_z by default): with the raw difference a
 *   10 m step costs 20 times a 0.5 m one, and a whole small building is cheaper to flatten than
 *   to keep; capped, the term stays a metric and mu behaves as the length it is meant to be.
 * - Ground: a plane fitted to the lowest point of each grid cell (trimmed least squares), or a
 *   fixed height; detected planes that coincide with it are merged into it. */

/* Ground handling of psimp_lift_options.ground_mode. */
enum { PSIMP_GROUND_FIT = 0, PSIMP_GROUND_FIXED = 1 };

typedef struct psimp_lift_options {
    double epsilon_z;       /* metres: truncation of the z-distance in eq. 14; 0 = default 0.5 */
    double mu;              /* metres: smallest feature size, weight of eq. 15; 0 = default 0.5 */
    double facade_floor;    /* lowest edge weight max(1 - p_e, floor); 0 = default 0.05 */
    double vertical_nz;     /* planes with |nz| below this are walls, never labels; 0 = default 0.3 */
    size_t min_inliers;     /* inliers of a plane in a cell that make it a candidate; 0 = default 3 */
    int ground_mode;        /* PSIMP_GROUND_FIT (default) or PSIMP_GROUND_FIXED (ground_z) */
    double ground_z;        /* metres: the ground height with PSIMP_GROUND_FIXED */
    double ground_cell;     /* metres: grid of lowest points for the fit; 0 = max(10, diag / 16) */
    double snap_z;          /* metres: heights of different planes at one vertex closer than this
                               share one mesh vertex at their midrange (roofs meeting at a ridge),
                               so faces are planar within snap_z / 2; 0 = default 0.02 */
    int no_ground;          /* 1: no polygons for the ground cells (default 0: ground on) */
    int no_bottoms;         /* 1: no footprint under each building (default 0: every building is
                               a closed solid: roof, walls and a downward footprint) */
    int max_cycles;         /* alpha-expansion cycles; 0 = default 100 */
    double pairwise_cap;    /* metres: height differences in eq. 15 are capped here, as eq. 14
                               caps the data term; 0 = default 2 epsilon_z; negative = no cap
                               (the paper's raw formula) */
    void *alloc_ctx;        /* passed to POLYSIMP_MALLOC/REALLOC/FREE */
    psimp_progress_fn progress; /* may be NULL; stage "lift"; return non-zero to cancel */
    void *progress_user;
} psimp_lift_options;
/* Defaults: every field 0 (see each field), ground fitted, ground and footprints on. */
PSIMP_API psimp_lift_options psimp_lift_options_default(void);

/* What the lift reads. Nothing is copied; every pointer must stay valid during the call. */
typedef struct psimp_lift_input {
    const psimp_partition *partition; /* the cells (typically simplified) */
    size_t point_count;
    const double *xyz;                /* 3 * point_count, world coordinates, metres */
    const int32_t *point_planes;      /* per point: index into planes or -1; may be NULL (then
                                         every non-vertical plane is a candidate everywhere) */
    size_t plane_count;
    const psimp_plane3 *planes;       /* world coordinates (n . p + d = 0) */
    const double *segment_facade;     /* partition->segment_count values in [0, 1]: the prior p_e
                                         of each input segment; may be NULL (0.5 everywhere) */
} psimp_lift_input;

/* A labelling of the partition's faces. Label 0 is the ground, label k + 1 is planes[k].
 * Heights are z = a (x - origin_x) + b (y - origin_y) + c, so UTM-sized coordinates keep their
 * precision. Free with psimp_lift_labelling_free. */
typedef struct psimp_lift_labelling {
    size_t face_count;
    psimp_index *face_label;     /* face_count */
    psimp_index *face_building;  /* face_count: building id, PSIMP_NONE for ground cells */
    size_t *face_points;         /* face_count: points binned to the face */
    size_t label_count;          /* plane_count + 1 */
    double *label_abc;           /* 3 * label_count: a, b, c of each label's height function */
    unsigned char *label_usable; /* label_count: 0 for vertical planes and planes merged into ground */
    double origin_x, origin_y;   /* world metres */
    size_t building_count;
    size_t assigned_points, unassigned_points; /* points inside / outside every cell */
    size_t candidate_entries;    /* (cell, candidate label) pairs given to the graph cut */
    size_t usable_labels;        /* labels that some cell may take */
    double energy_before, energy_after; /* graph-cut energy of the start labelling and the result */
    void *alloc_ctx;
} psimp_lift_labelling;
PSIMP_API void psimp_lift_labelling_free(psimp_lift_labelling *l);

/* Labels every face of input->partition (paper eq. 14 and 15, alpha-expansion).
 * Returns PSIMP_OK, PSIMP_ERR_INVALID_ARGUMENT (NULL partition, plane index out of range...),
 * PSIMP_ERR_NONFINITE, PSIMP_ERR_OUT_OF_MEMORY, PSIMP_ERR_TOO_LARGE or PSIMP_ERR_CANCELLED, with
 * `out` zeroed on failure. opt may be NULL (defaults). O(points + cells * candidates + graph cut). */
PSIMP_API psimp_result psimp_lift_label(const psimp_lift_input *input, const psimp_lift_options *opt,
                                        psimp_lift_labelling *out);

/* What the mesh building did. */
typedef struct psimp_lift_report {
    size_t cells, labels, labels_used, buildings;
    size_t roof_faces, wall_faces, ground_faces, faces, vertices;
    size_t assigned_points, unassigned_points;
    double energy_before, energy_after;
    size_t fallback_regions;     /* merged regions emitted cell by cell because their boundary
                                    could not be walked as one loop (mesh still closed) */
    char note[128];              /* first such reason, "" when none */
} psimp_lift_report;

/* Builds the 2.5D mesh of a labelling: roofs (cells of one label merged into simple polygons,
 * collinear vertices dropped), walls (vertical polygons along every edge whose sides differ in
 * height, split where the two planes cross, merged along straight runs), the box border closed
 * down to the ground, ground polygons and building footprints unless switched off. Groups:
 * "ground" and "building_<id>_roof|wall|ground" with kind and building id. World coordinates.
 * Faces are counter-clockwise seen from outside. Returns PSIMP_OK, _INVALID_ARGUMENT (labelling
 * not of this partition), _OUT_OF_MEMORY, _TOO_LARGE or _CANCELLED; `out` zeroed on failure.
 * report may be NULL. */
PSIMP_API psimp_result psimp_lift_mesh(const psimp_partition *partition, const psimp_lift_labelling *labelling,
                                       const psimp_lift_options *opt, psimp_mesh *out,
                                       psimp_lift_report *report);

/* psimp_lift_label then psimp_lift_mesh. report may be NULL. */
PSIMP_API psimp_result psimp_lift(const psimp_lift_input *input, const psimp_lift_options *opt,
                                  psimp_mesh *out, psimp_lift_report *report);
