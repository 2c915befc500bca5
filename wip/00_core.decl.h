/* =========================================================================
 * >>core   Version, configuration, results, common types                [api]
 * ========================================================================= */

#define PSIMP_VERSION_MAJOR 0
#define PSIMP_VERSION_MINOR 1
#define PSIMP_VERSION_PATCH 0
#define PSIMP_VERSION (PSIMP_VERSION_MAJOR * 10000 + PSIMP_VERSION_MINOR * 100 + PSIMP_VERSION_PATCH)


/* Result codes. Never renumbered; every error is negative. One X-macro list gives the enum and
 * the messages of psimp_result_string, so the two cannot drift. */
#define PSIMP__RESULT_LIST(X)                                                              \
    X(PSIMP_OK, 0, "success")                                                              \
    X(PSIMP_ERR_INVALID_ARGUMENT, -1, "invalid argument")                                  \
    X(PSIMP_ERR_OUT_OF_MEMORY, -2, "out of memory")                                        \
    X(PSIMP_ERR_TOO_LARGE, -3, "size too large (count or size arithmetic would overflow)")  \
    X(PSIMP_ERR_PARSE, -4, "malformed input")                                              \
    X(PSIMP_ERR_IO, -5, "input/output error")                                              \
    X(PSIMP_ERR_DEGENERATE, -6, "degenerate geometry")                                     \
    X(PSIMP_ERR_CANCELLED, -7, "cancelled by the progress callback")                       \
    X(PSIMP_ERR_UNSUPPORTED, -8, "unsupported format or feature")                          \
    X(PSIMP_ERR_NONFINITE, -9, "NaN or infinite coordinate")                               \
    X(PSIMP_ERR_NOT_FOUND, -10, "required element or property not found")                  \
    X(PSIMP_ERR_INTERNAL, -11, "internal consistency check failed")                        \
    X(PSIMP_ERR_LIMIT, -12, "iteration or size limit reached")

typedef enum psimp_result {
#define PSIMP__RESULT_ENUM(name, value, text) name = value,
    PSIMP__RESULT_LIST(PSIMP__RESULT_ENUM)
#undef PSIMP__RESULT_ENUM
    PSIMP__RESULT_FORCE_INT = 0x7fffffff
} psimp_result;

/* Returns a static English sentence for any value, including unknown ones. */
PSIMP_API const char *psimp_result_string(psimp_result r);
/* Returns "MAJOR.MINOR.PATCH". */
PSIMP_API const char *psimp_version_string(void);

/* Indices are 32-bit; PSIMP_NONE marks "no element". Counts are size_t. */
typedef uint32_t psimp_index;
#define PSIMP_NONE ((psimp_index)0xFFFFFFFFu)

/* Diagnostics for readers and builders: where the input went wrong, and why.
 * Pass NULL where you do not need them. */
typedef struct psimp_diag {
    size_t line;          /* 1-based text line, 0 when not applicable */
    size_t byte_offset;   /* byte offset in the input, or the index of the offending element */
    size_t skipped;       /* elements skipped and counted (for example NaN points) */
    char message[256];    /* human readable, always NUL-terminated */
} psimp_diag;

/* Progress callback shared by every long stage: `fraction` in [0, 1] within `stage` (a static
 * name such as "kinetic"). Return non-zero to cancel: the stage returns PSIMP_ERR_CANCELLED. */
typedef int (*psimp_progress_fn)(void *user, const char *stage, double fraction);

/* ---- common geometry types (world units unless a field says otherwise) ---- */
typedef struct psimp_vec2 { double x, y; } psimp_vec2;
typedef struct psimp_vec3 { double x, y, z; } psimp_vec3;
/* A 2D segment from (x0, y0) to (x1, y1). */
typedef struct psimp_segment2 { double x0, y0, x1, y1; } psimp_segment2;
/* Oriented line a x + b y + c = 0, in Euclidean normal form a^2 + b^2 = 1 (paper 6.1).
 * Its direction is (b, -a); its left side is a x + b y + c > 0. */
typedef struct psimp_line2 { double a, b, c; } psimp_line2;
/* Homogeneous point (x / w, y / w). */
typedef struct psimp_point2 { double x, y, w; } psimp_point2;
/* Plane n . p + d = 0 with |n| = 1. */
typedef struct psimp_plane3 { double nx, ny, nz, d; } psimp_plane3;

/* The similarity between world coordinates and the normalized frame in which the core works:
 * world = centre + scale * normalized. The normalized scene fits the unit disk (R = 1), so the
 * paper's thresholds (eta ~ 1e-16, d_P = d_L = 1e-5) mean there what the paper says. */
typedef struct psimp_frame { double cx, cy, scale; } psimp_frame;

/* A point cloud, as read by the readers (>>io) and consumed by detection (>>cloud) and the lift.
 * Arrays are owned by the cloud and freed by psimp_pointcloud_free. */
typedef struct psimp_pointcloud {
    size_t count;
    double *xyz;             /* 3 * count */
    double *normals;         /* 3 * count, or NULL */
    int32_t *labels;         /* count, or NULL: the integer property asked for by name */
    uint8_t *classification; /* count, or NULL: LAS classification */
    void *alloc_ctx;
} psimp_pointcloud;
PSIMP_API void psimp_pointcloud_free(psimp_pointcloud *cloud);

/* A polygon mesh, as written by the writers (>>io) and produced by the lift (>>lift).
 * Face f uses face_indices[face_offsets[f] .. face_offsets[f + 1]), counter-clockwise seen from
 * outside. face_group may be NULL; otherwise each face names one of `groups`. */
typedef struct psimp_mesh_group {
    char name[64];           /* e.g. "building_3_roof" */
    int kind;                /* PSIMP_SURFACE_* */
    psimp_index building;    /* building id, or PSIMP_NONE */
} psimp_mesh_group;
enum { PSIMP_SURFACE_NONE = 0, PSIMP_SURFACE_ROOF = 1, PSIMP_SURFACE_WALL = 2, PSIMP_SURFACE_GROUND = 3 };
typedef struct psimp_mesh {
    size_t vertex_count;
    double *positions;        /* 3 * vertex_count */
    size_t face_count;
    psimp_index *face_offsets;  /* face_count + 1 */
    psimp_index *face_indices;  /* face_offsets[face_count] */
    psimp_index *face_group;    /* face_count, or NULL */
    size_t group_count;
    psimp_mesh_group *groups;
    void *alloc_ctx;
} psimp_mesh;
PSIMP_API void psimp_mesh_free(psimp_mesh *mesh);

