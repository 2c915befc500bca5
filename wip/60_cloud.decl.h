/* =========================================================================
 * >>cloud   kd-tree, normals, plane detection by region growing (paper 4) [api]
 * =========================================================================
 * A kd-tree over the points gives k-nearest-neighbour and radius queries (public). Plane detection
 * finds the k nearest neighbours with a faster column grid (same exact answers), computes PCA
 * normals over them, grows regions from seeds taken in order of local
 * planarity over the kNN graph (distance-to-plane and normal-angle tests, plane refitted each
 * time a region doubles), merges adjacent coplanar regions, and reports planes, a label per
 * point and the region adjacency.
 * Thresholds left at 0 are derived from the data: the point spacing (from the median distance to
 * the k-th neighbour) and the noise (from the PCA residuals), so the same call works on airborne
 * LiDAR and on dense photogrammetry. Everything runs relative to the cloud centre (UTM data). */

/* A kd-tree over 3D points. Points are stored in tree order, relative to `centre`;
 * order[i] is the input index of tree point i. Free with psimp_kdtree_free. */
typedef struct psimp_kdtree {
    size_t count;
    double *points;          /* 3 * count, tree order, minus centre */
    psimp_index *order;      /* count: tree position -> input index */
    double centre[3];        /* world coordinates of the tree origin */
    size_t node_count;       /* inner nodes of the implicit balanced tree */
    double *split;           /* node_count split coordinates */
    unsigned char *axis;     /* node_count split axes (0, 1, 2) */
    int depth;               /* nodes at this depth are leaves */
    void *alloc_ctx;
} psimp_kdtree;

/* Builds a kd-tree over xyz (3 * count doubles, world coordinates). O(n log n).
 * Returns PSIMP_OK, PSIMP_ERR_INVALID_ARGUMENT (xyz NULL with count > 0), PSIMP_ERR_NONFINITE,
 * PSIMP_ERR_TOO_LARGE (count >= 2^32 - 1) or PSIMP_ERR_OUT_OF_MEMORY; `out` zeroed on failure.
 * count may be 0 (empty tree). alloc_ctx is passed to the allocation hooks. */
PSIMP_API psimp_result psimp_kdtree_build(const double *xyz, size_t count, void *alloc_ctx, psimp_kdtree *out);
/* The k nearest points of q (world coordinates), nearest first, ties by input index.
 * Writes min(k, count) input indices to out_index and, when out_dist2 is not NULL, their squared
 * distances (m^2). Returns the number written. k > 65 needs out_dist2 (else nothing is written
 * and 0 is returned). O(log n + k) typical, no allocation. */
PSIMP_API size_t psimp_kdtree_knn(const psimp_kdtree *tree, const double q[3], size_t k,
                                  psimp_index *out_index, double *out_dist2);
/* Input indices of the points within `radius` metres of q (distance <= radius), in tree order.
 * Writes at most `cap` of them (out may be NULL when cap is 0); returns how many there are. */
PSIMP_API size_t psimp_kdtree_radius(const psimp_kdtree *tree, const double q[3], double radius,
                                     psimp_index *out_index, size_t cap);
/* Frees the tree; accepts a zeroed tree and may be called twice. */
PSIMP_API void psimp_kdtree_free(psimp_kdtree *tree);

enum { PSIMP_PLANE_HORIZONTAL = 0, PSIMP_PLANE_SLOPED = 1, PSIMP_PLANE_VERTICAL = 2 };
enum { PSIMP_NORMALS_AUTO = 0, PSIMP_NORMALS_PCA = 1 };
enum { PSIMP_ORIENT_UP = 0, PSIMP_ORIENT_NONE = 1 };

typedef struct psimp_detected_plane {
    psimp_plane3 plane;      /* world coordinates, nz >= 0 for non-vertical planes */
    size_t inlier_count;
    double rms;              /* metres: RMS distance of the inliers to the plane */
    int kind;                /* PSIMP_PLANE_* */
    double centroid[3];      /* world coordinates of the inliers' centroid */
} psimp_detected_plane;

/* Detected planes, point labels and region adjacency. Free with psimp_planes_free. */
typedef struct psimp_planes {
    size_t plane_count;
    psimp_detected_plane *planes;
    size_t point_count;
    int32_t *labels;         /* per point, -1 = none */
    size_t adjacency_count;
    psimp_index *adjacency;  /* 2 * adjacency_count plane pairs i < j, sorted */
    void *alloc_ctx;
    /* the scales used, measured or given (read by >>segments) */
    double spacing;          /* metres: point spacing */
    double noise;            /* metres: noise */
    double distance_threshold; /* metres: distance threshold of the growth */
} psimp_planes;

typedef struct psimp_plane_options {
    double distance_threshold; /* metres: max point-to-plane distance; 0 = max(3 noise, 0.1 spacing) */
    double normal_threshold;   /* degrees: max normal deviation from the region plane; 0 = 5 x the
                                  angular noise of a PCA normal (from noise and spacing), clamped
                                  to [15, 45] */
    size_t min_region_size;    /* points; 0 = max(10, k) */
    int k;                     /* neighbours for normals and growth; 0 = 10 (clamped to [3, 64]) */
    double spacing;            /* metres; 0 = measured: median k-th neighbour distance * sqrt(pi/k) */
    double noise;              /* metres; 0 = measured: median PCA residual sqrt(lambda0), unbiased
                                  by sqrt((k + 1) / (k - 2)) */
    int normals;               /* PSIMP_NORMALS_AUTO (file normals when present, else PCA) or _PCA */
    int orientation;           /* PSIMP_ORIENT_UP (normals nz >= 0, aerial data) or _NONE */
    double horizontal_angle;   /* degrees: tilt up to this is horizontal; 0 = 5 */
    double vertical_angle;     /* degrees: within this of vertical is vertical; 0 = 10 */
    size_t min_adjacency;      /* neighbour contacts for two regions to be adjacent; 0 = 2 */
    double merge_angle;        /* degrees: adjacent regions closer than this merge when their union
                                  fits one plane with an RMS of at most max(distance_threshold / 2,
                                  1.2 x the RMS of the noisier part), capped at distance_threshold;
                                  0 = 10 */
    int no_merge;              /* 1: keep the regions as grown (0 = merge) */
    void *alloc_ctx;
    psimp_progress_fn progress; /* may be NULL; stages "normals", "planes" */
    void *progress_user;
} psimp_plane_options;

/* Unit normals by PCA over each point and its k nearest neighbours (the ones plane detection
 * uses), and optionally the planarity score lambda0 / (lambda0 + lambda1 + lambda2) (0 = flat).
 * k: 0 = 10 (clamped to [3, 64]); orientation: PSIMP_ORIENT_UP flips normals to nz >= 0.
 * out_normals: 3 * cloud->count doubles, in input order; out_planarity: cloud->count doubles, may
 * be NULL. Returns PSIMP_OK, PSIMP_ERR_INVALID_ARGUMENT, PSIMP_ERR_NONFINITE, PSIMP_ERR_TOO_LARGE
 * or PSIMP_ERR_OUT_OF_MEMORY (outputs then untouched). About 60 bytes a point of scratch. */
PSIMP_API psimp_result psimp_pointcloud_estimate_normals(const psimp_pointcloud *cloud, int k, int orientation,
                                                         void *alloc_ctx, double *out_normals,
                                                         double *out_planarity);

/* Defaults: every threshold 0 (derived from the data), k = 0 (10), PSIMP_NORMALS_AUTO,
 * PSIMP_ORIENT_UP, no allocation context, no progress. */
PSIMP_API psimp_plane_options psimp_plane_options_default(void);
/* Detects planes by region growing (paper section 4). Planes come in order of their seeds
 * (most planar first); labels index them. opt may be NULL for defaults.
 * Returns PSIMP_OK (also for 0 or 1 point: no planes), PSIMP_ERR_INVALID_ARGUMENT,
 * PSIMP_ERR_NONFINITE, PSIMP_ERR_TOO_LARGE, PSIMP_ERR_OUT_OF_MEMORY or PSIMP_ERR_CANCELLED, with
 * `out` zeroed on failure. Free with psimp_planes_free. O(n k) after an O(n log n) sort; peak
 * memory about 110 bytes a point besides the cloud (measured 107 at 1 M airborne points). */
PSIMP_API psimp_result psimp_planes_detect(const psimp_pointcloud *cloud, const psimp_plane_options *opt,
                                           psimp_planes *out);
/* Frees the planes; accepts a zeroed object and may be called twice. */
PSIMP_API void psimp_planes_free(psimp_planes *planes);
