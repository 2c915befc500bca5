/* polysimp.h v0.1.0 - point clouds of cities to concise, regular 3D building models. MIT, see end of file.

   An implementation of "Simplification of 2D Polygonal Partitions via Point-line Projective
   Duality, and Application to Urban Reconstruction": planes and line segments from a point cloud,
   a kinetic partition of the plane, its simplification by Riemannian gradient descent with robust
   combinatorial merges, and a graph-cut lift to a 2.5D mesh. C99, no dependencies but libc/libm.

   QUICK START
     In exactly one C or C++ file, define POLYSIMP_IMPLEMENTATION before including this header:
         | #define POLYSIMP_IMPLEMENTATION
         | #include "polysimp.h"
     Everywhere else just include "polysimp.h".

   CONFIGURATION (define before the include that has POLYSIMP_IMPLEMENTATION, unless noted)
     POLYSIMP_IMPLEMENTATION  unset        compile the implementation in this file
     POLYSIMP_STATIC          unset        everything `static` (define it everywhere you include)
     POLYSIMP_API             extern       linkage of public functions (define it everywhere)
     POLYSIMP_MALLOC(ctx, sz)              malloc(sz)      define all three or none;
     POLYSIMP_REALLOC(ctx, p, old, sz)     realloc(p, sz)  ctx is the alloc_ctx of the options,
     POLYSIMP_FREE(ctx, p, sz)             free(p)         sz may be 0 when unknown
     POLYSIMP_ASSERT(x)       assert(x)    internal invariants; ((void)0) silences it
     POLYSIMP_NO_STDIO        unset        drops the FILE and path helpers; memory readers stay

   PROMISES
     No global or static mutable state: every function is reentrant, distinct objects may be used
     from different threads, nothing starts threads. Every allocation goes through the hooks with
     the alloc_ctx of the call's options, and is freed on every error path. Outputs are zeroed on
     failure; every *_free accepts a zeroed object and may be called twice. Same input, options
     and build give bit-identical output. Double precision throughout the geometric core, in a
     normalized frame (centre at 0, scene in the unit disk); options stay in world units (metres).
     x87 builds (FLT_EVAL_METHOD != 0) and -ffast-math are not supported.

   CONTENTS (search for the tag; each appears twice: declarations, then implementation)
     >>core       version, configuration, result codes, common types, allocation
     >>geom2      homogeneous 2D lines and points (paper 6.1)
     >>exact      exact orientation predicates (floating-point expansions)
     >>partition  the partition structure, its frame and its validator
     >>kinetic    kinetic partition of 2D segments (paper 5)
     >>simplify   energy, Riemannian gradient, robust reductions (paper 6, appendix A)
     >>io         PLY, OBJ, XYZ, LAS readers and writers; segment text files
     >>cloud      kd-tree, normals, plane detection by region growing (paper 4)
     >>terrain    ground filter (SMRF) and terrain model: a filled grid of heights
     >>segments   3D line segments and their projection to 2D (paper 4)
     >>graphcut   max-flow and alpha-expansion
     >>lift       labelling cells with planes, the 2.5D mesh (paper 7)
     >>mesh       mesh checker and CityJSON writer
     >>svg        SVG pictures of partitions and meshes
     >>pipeline   psimp_reconstruct: the whole pipeline in one call

   The ABI is not promised across minor versions; new option fields go at the end.
*/
#ifndef POLYSIMP_H
#define POLYSIMP_H

#include <stddef.h>
#include <stdint.h>

#ifndef POLYSIMP_API
#  ifdef POLYSIMP_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define PSIMP_API static __attribute__((unused))
#    else
#      define PSIMP_API static
#    endif
#  else
#    define PSIMP_API extern
#  endif
#else
#  define PSIMP_API POLYSIMP_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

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


/* =========================================================================
 * >>geom2   Homogeneous 2D lines and points (paper 6.1)                   [api]
 * =========================================================================
 * Lines (a, b, c) are kept in Euclidean normal form a^2 + b^2 = 1, so that a x + b y + c is the
 * signed distance of (x, y) to the line, dot2d(L1, L2) is the cosine of their angle and
 * det(Li, Lj, Lk) is the concurrency measure D_ijk of paper equation 5. */

/* The oriented line through p then q, normalized; {0,0,0} when p == q. */
PSIMP_API psimp_line2  psimp_line2_join(psimp_vec2 p, psimp_vec2 q);
/* The homogeneous intersection point L1 x L2 (w = sin of the angle for normalized lines). */
PSIMP_API psimp_point2 psimp_line2_meet(psimp_line2 l1, psimp_line2 l2);
/* Rescales (a, b, c) so that a^2 + b^2 = 1; returns {0,0,0} when a = b = 0. */
PSIMP_API psimp_line2  psimp_line2_normalize(psimp_line2 l);
/* det(Li, Lj, Lk) = (Li x Lj) . Lk. */
PSIMP_API double       psimp_line2_det(psimp_line2 li, psimp_line2 lj, psimp_line2 lk);
/* a1 a2 + b1 b2: cosine of the angle between two normalized lines. */
PSIMP_API double       psimp_line2_dot2d(psimp_line2 l1, psimp_line2 l2);
/* Unoriented angle between two lines, in [0, pi/2] radians. */
PSIMP_API double       psimp_line2_angle(psimp_line2 l1, psimp_line2 l2);
/* Signed distance a x + b y + c of p to a normalized line (positive on the left of the direction (b, -a)). */
PSIMP_API double       psimp_line2_distance(psimp_line2 l, psimp_vec2 p);
/* Euclidean point of a homogeneous one; returns 0 when w == 0 (point at infinity). */
PSIMP_API int          psimp_point2_euclid(psimp_point2 p, psimp_vec2 *out);
/* The homogeneous line through two homogeneous points, p x q (not normalized). */
PSIMP_API psimp_line2  psimp_point2_join(psimp_point2 p, psimp_point2 q);

/* World <-> normalized frame (see psimp_frame). */
PSIMP_API psimp_vec2   psimp_frame_to_world(const psimp_frame *f, psimp_vec2 p);
PSIMP_API psimp_vec2   psimp_frame_from_world(const psimp_frame *f, psimp_vec2 p);
/* A normalized-frame line expressed in world coordinates (still normalized). */
PSIMP_API psimp_line2  psimp_frame_line_to_world(const psimp_frame *f, psimp_line2 l);
PSIMP_API psimp_line2  psimp_frame_line_from_world(const psimp_frame *f, psimp_line2 l);


/* =========================================================================
 * >>exact   Exact orientation predicates (floating-point expansions)      [api]
 * =========================================================================
 * Signs of small polynomials in double inputs, always exact: a floating-point filter first, then
 * Shewchuk-style expansions (two_sum, two_product by Dekker's split, no FMA reliance; grow, scale
 * and sum with zero elimination). Overflow and underflow are out of scope (keep |x| < 1e100).
 * How the kinetic partition uses them: input coordinates are normalized (scene in the unit disk,
 * power-of-two scale) and snapped to the grid 2^-40 (psimp_exact_snap). Collinearity of input segments is then an
 * exact property of the snapped points, differences of coordinates are exact doubles, and every
 * combinatorial decision (order of intersection points along a line, side tests, angular order
 * around a vertex) is a sign computed by the functions below, so no two decisions contradict. */

/* The snapping grid of the kinetic partition: 2^-40 normalized units (about 1e-12 of R). */
#define PSIMP_EXACT_GRID (1.0 / 1099511627776.0)
/* x rounded to the nearest multiple of PSIMP_EXACT_GRID (ties up); exact for |x| < 2^12. */
PSIMP_API double psimp_exact_snap(double x);

/* Sign of det[q - p, r - p]: +1 when p, q, r turn counter-clockwise (r left of p->q), -1 when
 * clockwise, 0 when collinear. Exact for any finite doubles. */
PSIMP_API int psimp_orient2d(psimp_vec2 p, psimp_vec2 q, psimp_vec2 r);
/* Sign of the cross product u.x v.y - u.y v.x, exact. */
PSIMP_API int psimp_exact_cross_sign(psimp_vec2 u, psimp_vec2 v);
/* Compares directions u and v (both non-zero) by their angle in [0, 2 pi) from the +x axis:
 * -1 when u comes first, 0 when they point the same way, +1 otherwise. Exact. */
PSIMP_API int psimp_exact_angle_compare(psimp_vec2 u, psimp_vec2 v);
/* Order along the line L = {p + t d} of its intersections I1, I2 with the lines M1 = {c1 + s m1}
 * and M2 = {c2 + s m2}: the sign of t(I1) - t(I2) (-1: I1 comes first in direction d). Returns 0
 * when the points coincide or when M1 or M2 is parallel to L (no intersection). Exact: the sign of
 * cross(c1 - p, m1) cross(d, m2) - cross(c2 - p, m2) cross(d, m1) times the signs of the
 * denominators. An endpoint e of a segment on L is the cut by the perpendicular (e, (-d.y, d.x)). */
PSIMP_API int psimp_exact_line_order(psimp_vec2 p, psimp_vec2 d, psimp_vec2 c1, psimp_vec2 m1,
                                     psimp_vec2 c2, psimp_vec2 m2);
/* Sign of det(L1, L2, L3) for the lines Li through the points pi, qi (Li = (pi, 1) x (qi, 1)):
 * 0 exactly when the three lines meet in one point, possibly at infinity (paper eq. 5). */
PSIMP_API int psimp_exact_line_det_sign(psimp_vec2 p1, psimp_vec2 q1, psimp_vec2 p2, psimp_vec2 q2,
                                        psimp_vec2 p3, psimp_vec2 q3);

/* =========================================================================
 * >>partition   The partition structure, its frame and its validator      [api]
 * =========================================================================
 * A convex polygonal partition of an axis-aligned box, in the line representation of paper 6.1:
 * lines carry explicit coordinates; vertices are intersections of lines; every edge lies on one
 * line, and all the edges that come from one input segment share its line. Faces are stored
 * face-major: face f owns the half-edges [first, first + count), counter-clockwise, and half-edge
 * h runs from its origin to the origin of the next half-edge of its face. Each half-edge knows the
 * twin in the neighbouring face (PSIMP_NONE on the box), which gives the face adjacency that the
 * lift needs. Geometry is stored in the normalized frame `frame` (R = 1); convert with
 * psimp_frame_to_world. The simplification moves lines and rebuilds this structure after each
 * round of merges, so nothing in it needs patching by hand. */

typedef struct psimp_partition_line {
    psimp_line2 line;           /* normalized frame, a^2 + b^2 = 1 */
    double fidelity[6];         /* M_i of paper eq. 3 without the l_min term, normalized frame,
                                   summed over the line's segments (M_f = M_i + M_j on merges):
                                   m00 m01 m02 m11 m12 m22 */
    psimp_index segment_first;  /* the line's input segments: line_segments[first .. first+count) */
    psimp_index segment_count;
    int is_boundary;            /* one of the four box sides: never moves */
} psimp_partition_line;

typedef struct psimp_partition_vertex {
    double x, y;                /* normalized frame */
    psimp_index line0, line1;   /* the two lines through it that define it (most transverse pair) */
} psimp_partition_vertex;

typedef struct psimp_partition_halfedge {
    psimp_index origin;         /* vertex it starts from */
    psimp_index line;           /* supporting line */
    psimp_index twin;           /* opposite half-edge in the neighbouring face; PSIMP_NONE on the box */
    psimp_index face;
} psimp_partition_halfedge;

typedef struct psimp_partition_face {
    psimp_index first, count;   /* half-edges [first, first + count), counter-clockwise */
} psimp_partition_face;

typedef struct psimp_partition {
    psimp_frame frame;          /* world = centre + scale * normalized */
    double box[4];              /* world xmin, ymin, xmax, ymax of the bounding box */
    size_t line_count, vertex_count, halfedge_count, face_count;
    psimp_partition_line *lines;
    psimp_partition_vertex *vertices;
    psimp_partition_halfedge *halfedges;
    psimp_partition_face *faces;
    size_t segment_count;       /* the input segments, world coordinates, in input order */
    psimp_segment2 *segments;
    size_t line_segment_count;  /* segment ids grouped by line (see psimp_partition_line) */
    psimp_index *line_segments;
    void *alloc_ctx;
} psimp_partition;

/* Frees everything the partition owns and zeroes it; accepts a zeroed partition, twice is fine. */
PSIMP_API void psimp_partition_free(psimp_partition *p);
/* Deep copy into `out` (zeroed on failure). */
PSIMP_API psimp_result psimp_partition_copy(const psimp_partition *p, psimp_partition *out);
/* Number of edges: twin pairs count once, box half-edges once. */
PSIMP_API size_t psimp_partition_edge_count(const psimp_partition *p);
/* Vertex position in world coordinates. */
PSIMP_API psimp_vec2 psimp_partition_vertex_world(const psimp_partition *p, psimp_index v);
/* Signed area of face f in world units (positive: counter-clockwise). */
PSIMP_API double psimp_partition_face_area(const psimp_partition *p, psimp_index f);
/* Number of pairs of lines meeting at a vertex whose angle is within tol_degrees of 90. */
PSIMP_API size_t psimp_partition_count_orthogonal(const psimp_partition *p, double tol_degrees);

/* The edges as world segments, one per edge (twins once), in half-edge order.
 * *out_segments: allocated with p->alloc_ctx; free with psimp_partition_free_array. */
PSIMP_API psimp_result psimp_partition_edges_world(const psimp_partition *p, psimp_segment2 **out_segments,
                                                   size_t *out_count);
/* Frees an array returned by psimp_partition_edges_world (bytes = count * element size). */
PSIMP_API void psimp_partition_free_array(const psimp_partition *p, void *array, size_t bytes);
/* The faces as a flat mesh at height z (world units): shared vertices, counter-clockwise seen
 * from above, input coordinates. out: free with psimp_mesh_free. */
PSIMP_API psimp_result psimp_partition_to_mesh(const psimp_partition *p, double z, psimp_mesh *out);

/* Verifies every invariant: indices in range; faces convex and counter-clockwise; face areas sum
 * to the box area (1e-9 relative); angles around every interior vertex sum to 2 pi and to pi on
 * the box (so no two faces overlap); twins reversed and on the same line; every edge on its line
 * and every vertex on all its lines within `tolerance` (normalized units, R = 1; 0 means 1e-7);
 * Euler's formula V - E + F = 1; two lines share at most one vertex; two vertices at most one
 * edge. A vertex where more than two lines meet (a fused point) is exact only to `tolerance`, so
 * the corners at it and at its neighbours may bend past flat by tolerance / edge length; any
 * vertex is off its lines by rounding, about 1e-16 / sin of their angle, and corners may bend by
 * that over the edge length too (besides 1e-9 rad).
 * Returns PSIMP_OK or PSIMP_ERR_INTERNAL with the first violation in `diag` (may be NULL).
 * O(n log n). */
PSIMP_API psimp_result psimp_partition_check(const psimp_partition *p, double tolerance, psimp_diag *diag);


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

/* =========================================================================
 * >>simplify   Energy, Riemannian gradient, robust reductions (paper 6, A)   [api]
 * =========================================================================
 * Simplifies a partition in place: lines move by Riemannian gradient descent on
 *   E = E_fidelity + lambda1 E_concurrent + lambda2 E_orthogonality        (eq. 1, 3-7, 11-12)
 * interlaced with combinatorial reductions (line fusion, point fusion, removal; 6.4, appendix A)
 * until a round makes none (Algorithm 1). Units: every option is in world units (metres, degrees)
 * and converted once to the normalized frame (R = 1) of the partition; E is measured in m^2, so
 * lambda1 is in metres (about the longest edge that a one-segment line collapses by translation)
 * and lambda2 in m^2 (rotating a segment of length l by d rad costs l^2 d^2 / 8; the pull to 90
 * degrees wins when d < 4 lambda2 / l^2). After every round the partition passes
 * psimp_partition_check at tolerance PSIMP_SIMPLIFY_TOLERANCE (normalized units). */

/* After every round the partition passes psimp_partition_check at this tolerance (normalized
 * frame, R = 1): rebuilt vertices lie on all their lines within it. Fused points are made
 * concurrent by refitting their extra lines; where refits are coupled in a cycle they settle only
 * to about the fusion distance (1e-6), so the tolerance is 4e-6: a few millimetres at city scale,
 * below the paper's d_P = 1e-5 at which points are identical anyway. */
#define PSIMP_SIMPLIFY_TOLERANCE 4e-6

/* Called after each outer round with the partition as it now is (valid). Return non-zero to
 * cancel: psimp_simplify then returns PSIMP_ERR_CANCELLED and leaves that partition. */
typedef int (*psimp_simplify_callback_fn)(void *user, int iteration, double energy, size_t lines,
                                          size_t vertices, size_t faces, const psimp_partition *p);

typedef struct psimp_simplify_options {
    double lambda1;     /* metres, >= 0; weight of concurrency (eq. 1, 6); 0 turns it off. Default 0.6 */
    double lambda2;     /* m^2, >= 0; weight of orthogonality (eq. 1, 7); 0 turns it off. Default 20 */
    double epsilon;     /* metres; largest |det| (edge length times sines) pulled to an edge
                           collapse (eq. 6); <= 0 means default 0.5 */
    double alpha_max;   /* degrees; largest deviation from 90 pulled to exact orthogonality
                           (eq. 7); <= 0 means default 5 */
    double l_min;       /* metres; eq. 3 rotation stabilization; <= 0 means default 1 */
    double alpha0;      /* first step of each round (unitless; 1 is a Newton step of the fidelity
                           term; a step never turns a line by more than alpha_max / 4 nor moves it
                           by more than epsilon / 4); <= 0 means default 0.5 */
    double r;           /* step ratio alpha_k = alpha0 r^k (eq. 12 schedule); once a whole descent
                           reduces nothing, the rounds go on with r^(1/2) (so that coupled L1 terms
                           settle exactly) until one again reduces nothing; outside (0, 1) means
                           default 0.8 */
    double alpha_min;   /* a round's descent stops when alpha <= alpha_min (Algorithm 1); small
                           enough for terms to fall below eta; <= 0 means default 1e-13 */
    double d_p;         /* normalized frame (R = 1): points closer than this are one point
                           (appendix A); <= 0 means default 1e-5 */
    double d_l;         /* normalized frame: lines with ||L -+ L'|| below this are one line;
                           <= 0 means default 1e-5. eta = d_p d_l^2 / (5 (1 + R^2)) (eq. 13) */
    int max_rounds;     /* bound on outer rounds; <= 0 means default 400 */
    void *alloc_ctx;    /* unused: the rebuilt arrays belong to the partition, so every allocation
                           uses p->alloc_ctx */
    psimp_simplify_callback_fn callback; /* may be NULL; after each outer round */
    void *callback_user;
    psimp_progress_fn progress;          /* may be NULL; stage "simplify", fraction of max_rounds */
    void *progress_user;
} psimp_simplify_options;

/* The defaults above, chosen on jittered rectilinear building partitions in metres. */
PSIMP_API psimp_simplify_options psimp_simplify_options_default(void);

typedef struct psimp_simplify_stats {
    size_t lines_in, lines_out, vertices_in, vertices_out, faces_in, faces_out;
    int iterations;          /* outer rounds run */
    size_t gradient_steps;   /* accepted gradient steps, over all rounds */
    size_t line_merges, point_merges, point_removals; /* reductions of kinds (a), (b1), (b2) */
    double energy_before, energy_after; /* eq. 1 in m^2 */
    size_t rejected_lines;   /* line steps refused by the validity guard of the descent (no step) */
    int rejected_rounds;     /* rounds whose first rebuild stayed invalid after the retries (then
                                lines near the bad spots were held and the round retried) */
    size_t squared_lines;    /* lines the last pass turned onto exact right angles (lambda2 > 0) */
} psimp_simplify_stats;

/* Simplifies p in place (paper Algorithm 1). opt may be NULL for defaults; out_stats may be NULL.
 * Returns PSIMP_OK; PSIMP_ERR_INVALID_ARGUMENT (bad options, no frame); PSIMP_ERR_OUT_OF_MEMORY;
 * PSIMP_ERR_CANCELLED. On any error p is left valid, at the last completed round.
 * Cost per round: O(T) per gradient step (T = number of triplets, linear in the edges; the retries
 * of blocked lines are local; after the first round only the terms near the last reductions)
 * times about log(alpha_min / alpha0) / log(r) steps, plus the reductions: O(n log n) per
 * propagation pass and per rebuild attempt. */
PSIMP_API psimp_result psimp_simplify(psimp_partition *p, const psimp_simplify_options *opt,
                                      psimp_simplify_stats *out_stats);

/* eta = d_p d_l^2 / (5 (1 + R^2)) (eq. 13): below it a triplet's |det| proves a reduction. */
PSIMP_API double psimp_simplify_eta(double d_p, double d_l, double radius);

/* Energy (eq. 1) of p's current lines in the normalized frame (that is E_world / scale^2), and if
 * out_derivative is not NULL (3 doubles per line) its Euclidean derivative D_i = dE/d(a, b, c) in
 * the normalized frame (sub-gradients: sign(0) = 0; zero where a min clamps; zero for box lines,
 * which never move and carry no fidelity). The terms are those psimp_simplify uses: triplets from
 * edges and from vertices with three or more lines, pairs of lines meeting at vertices (box lines
 * take part). opt may be NULL; out_energy may be NULL. Returns PSIMP_OK or an error. */
PSIMP_API psimp_result psimp_simplify_energy(const psimp_partition *p, const psimp_simplify_options *opt,
                                             double *out_energy, double *out_derivative);

/* Riemannian gradient of one line (eq. 11): U (U^T M U)^-1 U^T D, U = [[-b,0],[a,0],[0,1]].
 * metric: the full M_i of eq. 3 (m00 m01 m02 m11 m12 m22, l_min term included). Writes 3 doubles;
 * the result is tangent to the cylinder (orthogonal to (a, b, 0)). Returns 0 when the metric is
 * singular on the tangent plane (then a Euclidean gradient U U^T D is written). */
PSIMP_API int psimp_simplify_line_gradient(psimp_line2 line, const double metric[6], const double derivative[3],
                                           double out_gradient[3]);
/* One step of eq. 12: normalize(line - alpha gradient); a^2 + b^2 = 1 afterwards. */
PSIMP_API psimp_line2 psimp_simplify_line_step(psimp_line2 line, const double gradient[3], double alpha);

/* Appendix A cases for a triplet (Li, Lj, Lk) with P_ij = Li x Lj, P_ik = Li x Lk. */
enum {
    PSIMP_REDUCE_NONE = 0,      /* none holds */
    PSIMP_REDUCE_LINES_IJ = 1,  /* (a) ||Li -+ Lj|| < d_l */
    PSIMP_REDUCE_LINES_IK = 2,
    PSIMP_REDUCE_LINES_JK = 3,
    PSIMP_REDUCE_POINTS = 4,    /* (b1) ||P_ij - P_ik|| < d_p */
    PSIMP_REDUCE_OUTSIDE = 5    /* (b2) P_ij or P_ik outside the disk of radius R (or at infinity) */
};
/* Which reduction applies to the triplet, testing (a), then (b1), then (b2). Lines normalized. */
PSIMP_API int psimp_simplify_classify(psimp_line2 li, psimp_line2 lj, psimp_line2 lk, double d_p, double d_l,
                                      double radius);

/* =========================================================================
 * >>io   PLY, OBJ, XYZ, LAS readers and writers; segment text files    [api]
 * =========================================================================
 * Readers turn files (or memory buffers) into psimp_pointcloud / psimp_mesh / segment arrays;
 * writers do the reverse. Promises: bad input never crashes and is an error code with the text
 * line (diag->line) or byte offset (diag->byte_offset) and a message in diag; no allocation is
 * larger than the input can justify (header counts are capped by the bytes that remain);
 * non-finite point coordinates are skipped and counted in diag->skipped. Binary doubles round-trip
 * bit-exactly, ASCII uses %.17g. Text numbers are parsed independently of the C locale.
 * Writers need stdio (absent under POLYSIMP_NO_STDIO); the memory readers stay. */

/* ---- segment text files: one segment "x0 y0 x1 y1" per line ---- */

/* Parses the segment text format: one segment "x0 y0 x1 y1" per line (world units, metres);
 * blank lines and '#' comments (whole-line or after the numbers) are allowed; '\n' or "\r\n" ends
 * a line; lines may be of any length. Returns PSIMP_OK (0 segments for empty text),
 * PSIMP_ERR_PARSE (too few / too many numbers, garbage) or PSIMP_ERR_NONFINITE (NaN, inf or a
 * number that overflows a double), with diag->line the 1-based line and a message naming it.
 * text: need not be NUL-terminated; may be NULL when length is 0. alloc_ctx: allocator context.
 * out_segments: set to an array of *out_count segments (NULL when 0), free it with
 * psimp_segments_free_array; on failure set to NULL and *out_count to 0. diag: may be NULL. */
PSIMP_API psimp_result psimp_segments_parse_text(const char *text, size_t length, void *alloc_ctx,
                                                 psimp_segment2 **out_segments, size_t *out_count,
                                                 psimp_diag *diag);
/* Frees an array returned by the segment readers (NULL is fine). count: as returned. */
PSIMP_API void psimp_segments_free_array(void *alloc_ctx, psimp_segment2 *segments, size_t count);

/* ---- point clouds and meshes ---- */

/* File formats; AUTO sniffs the content: "ply", "LASF", a first statement that starts with a
 * letter (OBJ: v, f, g, mtllib, ...), else XYZ. */
typedef enum psimp_file_format {
    PSIMP_FORMAT_AUTO = 0,
    PSIMP_FORMAT_PLY = 1,
    PSIMP_FORMAT_OBJ = 2,
    PSIMP_FORMAT_XYZ = 3,
    PSIMP_FORMAT_LAS = 4
} psimp_file_format;

/* Options of the point-cloud readers. Zeroed fields mean: no label, keep every LAS class. */
typedef struct psimp_read_options {
    const char *label_property;   /* integer vertex property read into cloud->labels, e.g.
                                     "segment_index" (PLY only); NULL = none. When given and the
                                     file lacks it the reader returns PSIMP_ERR_NOT_FOUND. */
    uint32_t las_drop_classes[8]; /* LAS: bit (c & 31) of word (c >> 5) set drops the points of
                                     classification c (0..255); all zero keeps every point.
                                     See psimp_read_options_drop_las_class. */
    void *alloc_ctx;              /* passed to POLYSIMP_MALLOC/REALLOC/FREE */
} psimp_read_options;

/* Defaults: no label property, keep all classes, alloc_ctx NULL. */
PSIMP_API psimp_read_options psimp_read_options_default(void);
/* Marks LAS classification `cls` (0..255) to be dropped, e.g. 7 (low noise) or 2 (ground). */
PSIMP_API void psimp_read_options_drop_las_class(psimp_read_options *opt, unsigned cls);

/* Reads a point cloud from memory. format: PSIMP_FORMAT_* (AUTO sniffs).
 * PLY (ascii, binary little / big endian, every scalar type and alias, lists, extra elements):
 *   vertex x, y, z (+ nx, ny, nz when all three exist, + opt->label_property, converted to int32).
 * OBJ: `v` lines (a 4th coordinate or colours after x y z are ignored); other statements ignored.
 * XYZ: numbers separated by blanks, ',' or ';', '#' comments; the first data line fixes the
 *   column count (at least 3; exactly 6 means x y z nx ny nz; other counts keep x y z only) and a
 *   line with another count is PSIMP_ERR_PARSE. Empty text is 0 points.
 * LAS 1.0-1.4, point formats 0-10, uncompressed: scaled x, y, z and classification (formats 0-5:
 *   low 5 bits of byte 15; 6-10: byte 16) in cloud->classification; opt->las_drop_classes
 *   filters. LAZ (compressed) is PSIMP_ERR_UNSUPPORTED.
 * Points with a NaN or infinite coordinate are skipped, counted in diag->skipped and reported in
 * diag->message (the call still returns PSIMP_OK). Empty PLY or LAS input is PSIMP_ERR_PARSE.
 * opt: may be NULL (defaults). out: zeroed on failure; free with psimp_pointcloud_free.
 * diag: may be NULL. data need not be NUL-terminated. */
PSIMP_API psimp_result psimp_pointcloud_read_memory(const void *data, size_t size,
                                                    psimp_file_format format,
                                                    const psimp_read_options *opt,
                                                    psimp_pointcloud *out, psimp_diag *diag);
/* Reads a polygon mesh from memory: PLY (vertex x, y, z and face lists `vertex_indices` or
 * `vertex_index`) or OBJ (`v`, `f` in the forms i, i/t, i/t/n, i//n, negative indices relative,
 * `g` groups into mesh->groups and mesh->face_group). Faces with fewer than 3 vertices are
 * dropped and counted in diag->skipped; a non-finite vertex is PSIMP_ERR_NONFINITE (dropping it
 * would renumber the faces); an index out of range is PSIMP_ERR_PARSE.
 * out: zeroed on failure; free with psimp_mesh_free. diag: may be NULL. */
PSIMP_API psimp_result psimp_mesh_read_memory(const void *data, size_t size, psimp_file_format format,
                                              void *alloc_ctx, psimp_mesh *out, psimp_diag *diag);

#ifndef POLYSIMP_NO_STDIO
/* Reads a segment text file (see psimp_segments_parse_text); a missing file is PSIMP_ERR_IO. */
PSIMP_API psimp_result psimp_segments_load_text(const char *path, void *alloc_ctx,
                                                psimp_segment2 **out_segments, size_t *out_count,
                                                psimp_diag *diag);
/* Writes one segment per line with %.17g, so that reading it back gives the same doubles.
 * Returns PSIMP_ERR_NONFINITE (diag->byte_offset = segment index) for a NaN or infinite value,
 * PSIMP_ERR_IO when the file cannot be written. segments may be NULL when count is 0. */
PSIMP_API psimp_result psimp_segments_save_text(const char *path, const psimp_segment2 *segments,
                                                size_t count, psimp_diag *diag);

/* Reads a point cloud, choosing the reader by extension (.ply .obj .xyz .txt .las,
 * case-insensitive); .laz is PSIMP_ERR_UNSUPPORTED; other extensions sniff the content.
 * Large binary files are read in chunks (peak memory is the cloud plus about 1 MiB).
 * See psimp_pointcloud_read_memory for the rest. */
PSIMP_API psimp_result psimp_pointcloud_load(const char *path, const psimp_read_options *opt,
                                             psimp_pointcloud *out, psimp_diag *diag);
/* Writes the cloud as PLY (binary little endian, or ASCII with %.17g when ascii != 0): double
 * x y z, double nx ny nz when cloud->normals, uchar red green blue when rgb, int label when
 * cloud->labels, uchar classification when cloud->classification.
 * rgb: 3 * cloud->count bytes, may be NULL. */
PSIMP_API psimp_result psimp_pointcloud_save_ply(const char *path, const psimp_pointcloud *cloud,
                                                 const uint8_t *rgb, int ascii, psimp_diag *diag);
/* Reads a mesh by extension (.ply or .obj; others sniff). See psimp_mesh_read_memory. */
PSIMP_API psimp_result psimp_mesh_load(const char *path, void *alloc_ctx, psimp_mesh *out,
                                       psimp_diag *diag);
/* Writes a mesh by extension: .obj (vertices with %.17g, a `g` line each time the group of the
 * faces changes when mesh->face_group is set) or .ply (double x y z and a face list
 * `vertex_indices`; binary little endian, ASCII when ascii_ply != 0). Other extensions:
 * PSIMP_ERR_UNSUPPORTED. A face index out of range is PSIMP_ERR_INVALID_ARGUMENT. */
PSIMP_API psimp_result psimp_mesh_save(const char *path, const psimp_mesh *mesh, int ascii_ply,
                                       psimp_diag *diag);
#endif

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
 * the k-th neighbour) and the noise (from the PCA residuals, measured apart on facades, which are
 * often much noisier and sparser than roofs), so the same call works on airborne LiDAR and on
 * dense photogrammetry. Everything runs relative to the cloud centre (UTM data). */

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
    double facade_noise;     /* metres: noise measured on facades (normals within 30 degrees of
                                horizontal); equal to `noise` when given or too few facade points */
    double facade_distance_threshold; /* metres: the growth threshold of facade regions */
} psimp_planes;

typedef struct psimp_plane_options {
    double distance_threshold; /* metres: max point-to-plane distance; 0 = max(3 noise, 0.1 spacing),
                                  and for facade regions max(that, 3 x the facade noise) */
    double normal_threshold;   /* degrees: max normal deviation from the region plane; 0 = 5 x the
                                  angular noise of a PCA normal (from noise and spacing, per class),
                                  clamped to [15, 45], widened to 45 once a facade region has
                                  8 (k + 1) points */
    size_t min_region_size;    /* points; 0 = max(10, 2 (k + 1)) */
    int k;                     /* neighbours for normals and growth; 0 = 10 (clamped to [3, 64]) */
    double spacing;            /* metres; 0 = measured: median k-th neighbour distance * sqrt(pi/k) */
    double noise;              /* metres; 0 = measured: median PCA residual sqrt(lambda0), unbiased
                                  by sqrt((k + 1) / (k - 2)), over the points whose PCA normal is
                                  more than 30 degrees from horizontal; the facade points (the
                                  others) get their own figure. Given, it serves both */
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

/* =========================================================================
 * >>terrain   Ground filter (SMRF) and terrain model                      [api]
 * =========================================================================
 * psimp_ground_filter labels the points of a cloud ground / not ground when the file has no
 * classes: the simple morphological filter (SMRF, Pingel, Clarke and McBride 2013) on a grid of
 * lowest points, opened by growing windows with slope-scaled thresholds, then every point tested
 * against the interpolated provisional terrain with a slope-dependent tolerance.
 * psimp_terrain_build turns ground points into a regular grid of heights with every hole filled
 * (water, under buildings), for the ground faces, the foot of the walls and the lift's ground
 * label. Both run in O(n + grid) time and memory, deterministic, in world metres. */

/* ---- ground filter ---- */
typedef struct psimp_ground_options {
    double cell;             /* metres: grid cell of the filter; 0 = derived (about 1 m, from the point spacing) */
    double max_window;       /* metres: largest morphological window (the largest building to remove); 0 = 20 */
    double slope;            /* rise over run of the terrain the filter keeps; 0 = 0.15 */
    double elevation_threshold; /* metres; 0 = derived default */
    double elevation_scale;  /* SMRF's scaling factor; 0 = derived default */
    void *alloc_ctx;
    psimp_progress_fn progress; void *progress_user; /* stage "ground" */
} psimp_ground_options;
/* Defaults: every field 0 (derived), no allocation context, no progress. The derived values:
 * cell = max(1 m, point spacing), the spacing from the points' occupied area; max_window = 20 m,
 * the half-width of the largest square window (objects up to about 40 m across are removed);
 * slope = 0.15; elevation_threshold = 0.3 x cell; elevation_scale = 1.25 (a point is ground when
 * it lies within elevation_threshold + elevation_scale x the local slope of the provisional
 * terrain, above or below). */
PSIMP_API psimp_ground_options psimp_ground_options_default(void);
/* Labels every point of the cloud. out_class: cloud->count bytes, 2 = ground, 1 = not ground.
 * opt may be NULL (defaults). Returns PSIMP_OK (also for 0 points), PSIMP_ERR_INVALID_ARGUMENT,
 * PSIMP_ERR_NONFINITE, PSIMP_ERR_TOO_LARGE (a given cell would make more than 2^27 cells; a
 * derived one is doubled until the grid has at most max(2^20, 4 n) cells),
 * PSIMP_ERR_OUT_OF_MEMORY or PSIMP_ERR_CANCELLED; out_class is meaningful only on PSIMP_OK. */
PSIMP_API psimp_result psimp_ground_filter(const psimp_pointcloud *cloud, const psimp_ground_options *opt, uint8_t *out_class);

/* ---- terrain model: a regular grid of heights over the xy box of the points given, holes filled ---- */
typedef struct psimp_terrain {
    double x0, y0, cell;     /* world metres: lower-left corner of node (0,0), node spacing */
    size_t nx, ny;           /* nodes */
    double *z;               /* nx * ny heights (world metres), row-major (y then x); every node filled */
    unsigned char *support;  /* nx * ny: 1 where a ground point lies within half a cell (x and y) of the node, 0 where the height was filled */
    unsigned char *covered;  /* nx * ny: 1 where any input point (ground or not) lies within about 2 m (xy) of the node: the data area */
    double rms;              /* metres: RMS of the ground points' residuals to the surface */
    void *alloc_ctx;
} psimp_terrain;
/* xyz: 3*count world coords; is_ground: count bytes, nonzero = a ground point (NULL = all ground;
 * the classes 2 / 1 of psimp_ground_filter are both nonzero: pass class == 2).
 * Every point (ground or not) marks `covered`. cell: 0 = derived (about 1 m, at least 2 point spacings of the ground points).
 * A node's height is the median of the ground points nearest to it (within half a cell in x and y);
 * nodes without one are filled smoothly from the others (coarse-to-fine membrane fill).
 * Returns PSIMP_OK, PSIMP_ERR_INVALID_ARGUMENT (xyz NULL, count 0, cell < 0 or not finite),
 * PSIMP_ERR_NONFINITE, PSIMP_ERR_DEGENERATE (no ground point), PSIMP_ERR_TOO_LARGE (a given cell
 * would make more than 2^27 nodes; a derived one is doubled until the grid has at most
 * max(2^20, 4 count) nodes) or PSIMP_ERR_OUT_OF_MEMORY; `out` zeroed on failure.
 * Free with psimp_terrain_free. */
PSIMP_API psimp_result psimp_terrain_build(const double *xyz, size_t count, const uint8_t *is_ground, double cell, void *alloc_ctx, psimp_terrain *out);
/* bilinear height at world (x, y); outside the grid: the height at the nearest point of the grid (clamped). */
PSIMP_API double psimp_terrain_height(const psimp_terrain *t, double x, double y);
/* 1 when (x, y) is in the data area (nearest node covered), else 0 */
PSIMP_API int psimp_terrain_covered(const psimp_terrain *t, double x, double y);
/* Frees the terrain; accepts a zeroed object and may be called twice. */
PSIMP_API void psimp_terrain_free(psimp_terrain *t);
/* The terrain as a mesh: two triangles per grid square whose 4 nodes pass `keep` (a callback
 * returning nonzero for a square (i, j) to emit; NULL = every square with all 4 nodes covered),
 * one group "ground" of kind PSIMP_SURFACE_GROUND, building PSIMP_NONE, faces counter-clockwise seen from above.
 * Square (i, j) has the nodes (i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1); only nodes of emitted
 * squares become vertices, in node order. `out` zeroed on failure; free with psimp_mesh_free. */
typedef int (*psimp_terrain_keep_fn)(void *user, const psimp_terrain *t, size_t i, size_t j);
PSIMP_API psimp_result psimp_terrain_mesh(const psimp_terrain *t, psimp_terrain_keep_fn keep, void *user, void *alloc_ctx, psimp_mesh *out);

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

/* =========================================================================
 * >>graphcut   Max-flow and alpha-expansion (paper section 7, [BVZ01])      [api]
 * ========================================================================= */
/* A Boykov-Kolmogorov max-flow / min-cut solver (augmenting paths on two search trees that are
 * kept between augmentations; iterative, no recursion) with double capacities, usable alone, and
 * alpha-expansion [Boykov, Veksler, Zabih 2001] over it for pairwise costs that depend on both
 * labels (a metric, not only Potts), with sparse unaries so that thousands of labels work.
 * Each expansion move uses the Kolmogorov-Zabih construction of the four values V(a,a) = 0,
 * V(a,lv), V(lu,a), V(lu,lv); a term that is not regular (the metric's triangle inequality fails)
 * is truncated for that move, and every move is kept only if the true energy decreases, so the
 * energy never increases. Deterministic: same input, same labels, bit for bit. */

/* ---- max-flow ---- */
struct psimp__maxflow_node;
/* A flow network: nodes 0..node_count-1 plus the source s and the sink t.
 * Zero it or psimp_maxflow_init it; free with psimp_maxflow_free. Fields are read-only. */
typedef struct psimp_maxflow {
    size_t node_count, node_capacity;
    size_t arc_count, arc_capacity;      /* arcs come in pairs: 2 per edge */
    psimp_index *parent;                 /* private: search trees (node_capacity) */
    struct psimp__maxflow_node *nodes;   /* private: search state (node_capacity) */
    unsigned char *sink;                 /* private: tree sides (node_capacity) */
    double *tr;                          /* private: terminal residuals (node_capacity) */
    psimp_index *first;                  /* private: arcs of node i, once sorted (node_capacity + 1) */
    psimp_index *head, *sister;          /* private (arc_capacity) */
    double *rcap;                        /* private: residual capacities (arc_capacity) */
    psimp_index *head_b, *sister_b;      /* private: the other buffers of the arc sort */
    double *rcap_b;                      /* private */
    psimp_index *arc_pos;                /* private: position of each added arc after the sort */
    psimp_index *orphans;                /* private scratch (node_capacity) */
    psimp_index *marked;                 /* private: nodes changed since the last solve */
    unsigned char *mark;                 /* private: flags of `marked` (node_capacity) */
    size_t marked_count;                 /* private */
    psimp_index time;                    /* private: clock of the search-tree heuristics */
    int compact;                         /* private: arcs sorted by tail since the last change */
    double flow;                         /* the value of the last solve (includes constants) */
    int solved;                          /* 1 after psimp_maxflow_solve until the next change */
    void *alloc_ctx;
} psimp_maxflow;

/* Prepares an empty network with room for node_hint nodes and edge_hint edges (both may be 0;
 * the arrays grow as needed). Returns PSIMP_OK or PSIMP_ERR_OUT_OF_MEMORY / _TOO_LARGE with
 * *mf zeroed. alloc_ctx is passed to the allocation hooks. */
PSIMP_API psimp_result psimp_maxflow_init(psimp_maxflow *mf, size_t node_hint, size_t edge_hint,
                                          void *alloc_ctx);
/* Adds `count` nodes with no terminal capacity; *out_first (may be NULL) gets the first index.
 * At most 2^32 - 4 nodes. Returns PSIMP_OK, _OUT_OF_MEMORY or _TOO_LARGE. */
PSIMP_API psimp_result psimp_maxflow_add_node(psimp_maxflow *mf, size_t count, psimp_index *out_first);
/* Adds the edge u -> v of capacity cap and v -> u of capacity rev_cap (both finite, >= 0).
 * u == v is ignored. Returns PSIMP_OK, _INVALID_ARGUMENT (index or negative capacity),
 * _NONFINITE, _OUT_OF_MEMORY or _TOO_LARGE (at most 2^31 - 2 edges). */
PSIMP_API psimp_result psimp_maxflow_add_edge(psimp_maxflow *mf, psimp_index u, psimp_index v,
                                              double cap, double rev_cap);
/* Adds capacity s -> u (cap_source, paid when u ends on the sink side) and u -> t (cap_sink,
 * paid when u ends on the source side). Calls accumulate. Either may be negative: only their
 * difference goes into the network, and min(cap_source, cap_sink) is added to the flow as a
 * constant, so solve minimizes the cut cost of the energy these terms describe.
 * Returns PSIMP_OK, _INVALID_ARGUMENT (index) or _NONFINITE. */
PSIMP_API psimp_result psimp_maxflow_add_tweights(psimp_maxflow *mf, psimp_index u,
                                                  double cap_source, double cap_sink);
/* Computes a maximum flow, hence a minimum s-t cut. *out_flow (may be NULL) gets its value,
 * constants of add_tweights included. Deterministic; allocates nothing. Returns PSIMP_OK or
 * _INVALID_ARGUMENT. The network may be extended afterwards (nodes, edges, terminal weights)
 * and solved again: the flow found so far is kept and the new value is the new maximum. */
PSIMP_API psimp_result psimp_maxflow_solve(psimp_maxflow *mf, double *out_flow);
/* After solve: 1 when node u is on the source side of the minimum cut, else 0. Nodes that
 * either side would fit go to the source side (the sink side is the set of nodes that can still
 * reach t in the residual network). */
PSIMP_API int psimp_maxflow_is_source_side(const psimp_maxflow *mf, psimp_index u);
/* Removes every node and edge, keeping the memory for the next network. */
PSIMP_API void psimp_maxflow_clear(psimp_maxflow *mf);
/* Frees the network; accepts a zeroed object, can be called twice. */
PSIMP_API void psimp_maxflow_free(psimp_maxflow *mf);

/* ---- alpha-expansion ---- */
/* Full cost of edge `edge` when its two nodes take these labels (label_u for edge_nodes[2e],
 * label_v for edge_nodes[2e + 1]). Must be finite and 0 when label_u == label_v (the solver
 * never asks for equal labels). For the expansion guarantee it should be a metric. */
typedef double (*psimp_pairwise_fn)(void *user, psimp_index edge, psimp_index label_u, psimp_index label_v);

/* A labelling problem: E(L) = sum_i D_i(L_i) + sum_e V_e(L_u, L_v). */
typedef struct psimp_graphcut_problem {
    size_t node_count, label_count, edge_count;
    const double *unary_dense;        /* node_count * label_count row-major, or NULL to use the sparse form */
    const psimp_index *unary_offsets; /* sparse form: node_count + 1 offsets into unary_labels/unary_costs */
    const psimp_index *unary_labels;  /* candidate labels of each node (any order, no repeats) */
    const double *unary_costs;
    double unary_missing;             /* cost of a label absent from a node's sparse list; INFINITY (HUGE_VAL) forbids it */
    const psimp_index *edge_nodes;    /* 2 * edge_count node pairs */
    const double *edge_weights;       /* Potts weight per edge (paid when labels differ) when pairwise == NULL; may be NULL then all 1 */
    psimp_pairwise_fn pairwise;       /* NULL = Potts with edge_weights */
    void *pairwise_user;
} psimp_graphcut_problem;

typedef struct psimp_graphcut_options {
    int max_cycles;             /* cycles over all labels; 0 = default 100 */
    void *alloc_ctx;            /* passed to POLYSIMP_MALLOC/REALLOC/FREE */
    psimp_progress_fn progress; /* may be NULL; stage "graphcut"; return non-zero to cancel */
    void *progress_user;
    int reuse_networks;         /* 0 = default: keep one max-flow network per label and update it
                                   between moves (flow and search trees reused) when all fit in
                                   256 MiB (counted as 68 bytes per node + 36 per edge, per label);
                                   1 = always; -1 = never (rebuild every move, least memory) */
} psimp_graphcut_options;
/* What a run did (psimp_graphcut_expand_stats). */
typedef struct psimp_graphcut_stats {
    int cycles;                 /* cycles over the labels that were started */
    size_t moves_tried;         /* max-flow problems solved */
    size_t moves_accepted;      /* moves that lowered the energy */
    int converged;              /* 1 when the last cycle changed nothing (0: max_cycles reached) */
} psimp_graphcut_stats;
/* Defaults: max_cycles 100, no progress, default allocator. */
PSIMP_API psimp_graphcut_options psimp_graphcut_options_default(void);

/* Energy of a labelling: sum of unaries plus pairwise terms. INFINITY when a node has a
 * forbidden label; NaN when the problem or a label is invalid (no other validation). */
PSIMP_API double psimp_graphcut_energy(const psimp_graphcut_problem *problem, const psimp_index *labels);

/* Alpha-expansion until no expansion lowers the energy, or max_cycles cycles.
 * labels: in: the initial labelling, or all PSIMP_NONE to start from each node's cheapest label
 * (ties to the lowest); a PSIMP_NONE entry or a forbidden initial label is replaced by the
 * node's cheapest label. out: the result. Labels where unary is INFINITY are never chosen.
 * Each move is an exact minimum cut (Kolmogorov-Zabih construction, ties to "keep") over the
 * nodes that may take alpha; a label no node can take is skipped, and so is a label tried since
 * the labelling last changed. A pairwise term that is not regular for a move (the triangle
 * inequality V(a,c) <= V(a,b) + V(b,c) fails) is truncated for that move: V(l_u,l_v) is taken
 * as V(l_u,alpha) + V(alpha,l_v), so the move is then only approximately best; with a metric
 * (Potts, |h(a) - h(b)| w) every move is optimal and the BVZ bound E <= 2c E* holds.
 * out_energy_before / out_energy_after (may be NULL): energy of the given labelling and of the
 * result; after <= before always. opt may be NULL (defaults). Reaching max_cycles is not an
 * error (the labelling is still the best found).
 * Returns PSIMP_OK; _INVALID_ARGUMENT (bad index, a label out of range, a repeated sparse
 * label, a node with no allowed label); _NONFINITE (NaN or -INFINITY cost, a non-finite edge
 * weight or pairwise value); _OUT_OF_MEMORY; _TOO_LARGE; _CANCELLED. On error `labels` is left
 * as given and the energies are 0. Memory: O(nodes + edges + sparse entries + labels), times
 * the label count when networks are kept (options.reuse_networks). */
PSIMP_API psimp_result psimp_graphcut_expand(const psimp_graphcut_problem *problem,
                                             const psimp_graphcut_options *opt, psimp_index *labels,
                                             double *out_energy_before, double *out_energy_after);
/* psimp_graphcut_expand, also reporting what it did in *out_stats (may be NULL; zeroed on error). */
PSIMP_API psimp_result psimp_graphcut_expand_stats(const psimp_graphcut_problem *problem,
                                                   const psimp_graphcut_options *opt, psimp_index *labels,
                                                   double *out_energy_before, double *out_energy_after,
                                                   psimp_graphcut_stats *out_stats);

/* ---- text format of `polysimp graphcut` ---- */
/* A problem read from text: '#' comment lines and blank lines anywhere, then a line
 * `nodes N labels K edges E`, N lines of K unary costs ("inf" forbids a label), E lines `u v w`
 * (0-based nodes, Potts weight w paid when the two labels differ). Free with
 * psimp_graphcut_text_free; `problem` points into the object's arrays. */
typedef struct psimp_graphcut_text {
    psimp_graphcut_problem problem;
    double *unary;         /* node_count * label_count */
    psimp_index *edge_nodes;
    double *edge_weights;
    void *alloc_ctx;
} psimp_graphcut_text;
/* Parses `size` bytes of text (need not be NUL-terminated). Checks every count against the text
 * size before allocating. Returns PSIMP_OK, _PARSE (diag gets the 1-based line and a message),
 * _NONFINITE (NaN, -inf, infinite weight), _OUT_OF_MEMORY or _TOO_LARGE; `out` zeroed on error.
 * diag and alloc_ctx may be NULL. */
PSIMP_API psimp_result psimp_graphcut_parse_text(const char *text, size_t size, void *alloc_ctx,
                                                 psimp_graphcut_text *out, psimp_diag *diag);
PSIMP_API void psimp_graphcut_text_free(psimp_graphcut_text *t);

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
 * - Cells without points cost 0 for every candidate: the smoothness term alone decides. They are
 *   transparent for candidates: a cluster of empty slivers inside a roof takes its candidates
 *   from the non-empty cells around it (else the ground would be its only choice: holes).
 * - After the graph cut the used planes are refitted to the points of their cells, and two roof
 *   planes that meet along an edge within epsilon_z at both ends, at an angle (a ridge or a hip),
 *   are constrained to meet exactly on that edge, greedily and only while no plane fits its
 *   points worse than 1.5 times its free fit (or the pooled RMS of all fits, if larger): the
 *   partition is never moved (footprint angles stay), and ridges need no sliver walls.
 *   no_refit keeps the detected planes.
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
    int no_refit;           /* 1: keep the detected planes (default 0: after the graph cut the used
                               planes are refitted to their cells' points, and roofs meeting along
                               an edge within epsilon_z are made to meet exactly there) */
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
 * down to the ground, ground polygons and building footprints unless switched off. A straight
 * facade is one wall polygon even where the roof above it (or below it) steps: its top (bottom)
 * climbs the step. Groups:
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

/* =========================================================================
 * >>mesh   Mesh checker and CityJSON writer                                [api]
 * =========================================================================
 * The checker follows val3dity's ideas for polygonal surfaces: every face planar (distance of
 * its vertices to the Newell plane through their centroid), not degenerate (3 distinct vertices,
 * non-zero area), not self-intersecting (sides tested pairwise in the face's plane); then, per
 * shell (the faces of one building, as given by the groups; faces of no building form one open
 * shell), every edge used once in each direction (orientation), twice in all (closed), and
 * closed shells enclose a positive volume (normals outwards).
 * The CityJSON writer streams CityJSON 2.0 through a callback: one Building per building id,
 * RoofSurface / WallSurface / GroundSurface semantics, LoD 2.2, Solid when the building's faces
 * close, MultiSurface otherwise; integer vertices with a transform (millimetres by default).
 * Faces of no building (the ground cells) are not written. */

typedef struct psimp_mesh_check_options {
    double planarity_tolerance; /* metres: largest vertex distance to the face plane; 0 = 0.01
                                   (val3dity's default; the lift's snap_z / 2 fits under it) */
    double area_tolerance;      /* m^2: faces of smaller area are degenerate; 0 = 1e-8 */
    int require_closed;         /* 1: an edge used once in a building shell is a problem */
    int single_shell;           /* 1: the whole mesh is one shell (e.g. a 2.5D surface) */
    void *alloc_ctx;
} psimp_mesh_check_options;
/* Defaults: the tolerances above, require_closed 0, shells by building. */
PSIMP_API psimp_mesh_check_options psimp_mesh_check_options_default(void);

enum {
    PSIMP_MESH_PROBLEM_INDEX = 1,        /* a vertex index out of range or a face under 3 vertices */
    PSIMP_MESH_PROBLEM_DEGENERATE = 2,   /* a repeated vertex or a face of (almost) zero area */
    PSIMP_MESH_PROBLEM_NONPLANAR = 3,
    PSIMP_MESH_PROBLEM_SELF_INTERSECTION = 4,
    PSIMP_MESH_PROBLEM_ORIENTATION = 5,  /* an edge used twice in the same direction in a shell */
    PSIMP_MESH_PROBLEM_BOUNDARY = 6,     /* an edge used once in a building shell (require_closed) */
    PSIMP_MESH_PROBLEM_NONMANIFOLD = 7,  /* an edge used more than twice in a shell */
    PSIMP_MESH_PROBLEM_INVERTED = 8      /* a closed shell of negative volume */
};
typedef struct psimp_mesh_problem {
    int kind;                 /* PSIMP_MESH_PROBLEM_* */
    psimp_index face;         /* the face, or the first face of the edge or shell */
    psimp_index v0, v1;       /* the edge's vertices, or PSIMP_NONE */
    double value;             /* planarity error (m), area (m^2) or volume (m^3); else 0 */
} psimp_mesh_problem;

#define PSIMP_MESH_MAX_PROBLEMS 8
typedef struct psimp_mesh_check_report {
    size_t faces, vertices, edges;          /* edges: distinct (shell, vertex pair) */
    size_t index_errors, degenerate_faces, nonplanar_faces, self_intersecting_faces;
    size_t orientation_errors, boundary_edges, nonmanifold_edges;
    size_t shells, closed_shells, inverted_shells;
    double max_planarity_error;             /* metres */
    size_t problem_count;                   /* all problems found */
    psimp_mesh_problem problems[PSIMP_MESH_MAX_PROBLEMS]; /* the first ones */
    int valid;                              /* 1 when problem_count == 0 */
} psimp_mesh_check_report;

/* Checks the mesh and fills *report (counts and the first problems). Returns PSIMP_OK when the
 * check ran (see report->valid), PSIMP_ERR_INVALID_ARGUMENT or PSIMP_ERR_OUT_OF_MEMORY.
 * opt may be NULL (defaults). O(n log n) in the number of face corners, plus O(k^2) per face of
 * k vertices for self-intersection. */
PSIMP_API psimp_result psimp_mesh_check(const psimp_mesh *mesh, const psimp_mesh_check_options *opt,
                                        psimp_mesh_check_report *report);

/* Output callback: write `size` bytes; return 0 on success, non-zero on failure (-> _IO).
 * Same contract as psimp_write_fn of >>svg. */
typedef int (*psimp_mesh_write_fn)(void *user, const void *data, size_t size);

typedef struct psimp_cityjson_options {
    int decimals;             /* vertex precision 10^-decimals metres, 0..9; 0 = default 3 (mm) */
    const char *reference_system; /* metadata.referenceSystem, e.g.
                                 "https://www.opengis.net/def/crs/EPSG/0/32631"; may be NULL */
    const char *id_prefix;    /* CityObject ids are prefix + building id; NULL = "building_" */
    void *alloc_ctx;
} psimp_cityjson_options;
PSIMP_API psimp_cityjson_options psimp_cityjson_options_default(void);

/* Streams the mesh as CityJSON 2.0 through `write` (the JSON is never held in memory: memory is
 * O(vertices + faces) indices). Buildings come from the groups' building ids and kinds; a mesh
 * without groups is written as one building. Returns PSIMP_OK, _INVALID_ARGUMENT, _NONFINITE,
 * _OUT_OF_MEMORY, _TOO_LARGE or _IO (the callback failed). opt may be NULL. */
PSIMP_API psimp_result psimp_cityjson_write(const psimp_mesh *mesh, const psimp_cityjson_options *opt,
                                            psimp_mesh_write_fn write, void *user);
#ifndef POLYSIMP_NO_STDIO
/* psimp_cityjson_write to a file (conventionally *.city.json). Returns _IO when the file cannot
 * be written. */
PSIMP_API psimp_result psimp_cityjson_save(const char *path, const psimp_mesh *mesh,
                                           const psimp_cityjson_options *opt);
#endif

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
/* Every sub-option at its own default, simplification on, except the simplification's epsilon:
 * 0, derived from the point spacing (psimp_reconstruct_epsilon). */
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

/* The simplification's epsilon (metres) for partitions from a point cloud: `epsilon` itself when
 * positive (the user's choice), else PSIMP_RECONSTRUCT_EPSILON_SPACINGS times the point spacing
 * that psimp_planes_detect measured (0.5, psimp_simplify's default, when it measured none).
 * Why: where a roof outline lies is known to about a point spacing, so lines closer than that
 * are not told apart by the data, while the default 0.5 m moved walls off their points: on
 * generated scenes of 8 buildings (seeds 21 to 30, spacing 0.33 m) the RMS distance to the mesh
 * rose by up to 38% over no simplification at 0.5 m, and by at most 4.1% at 0.6 spacing, with
 * 2.1% fewer facets in all (fewer on 7 of the 10). On the scanned building of the project's
 * exploration data (spacing 0.18 m; RMS of all its points, clutter included) 0.5 m gives 158
 * faces and 65% more RMS than no simplification (202 faces); 0.6 spacing gives 187 faces and
 * 22% more, all of the excess in cells on the scan border. */
#define PSIMP_RECONSTRUCT_EPSILON_SPACINGS 0.6
PSIMP_API double psimp_reconstruct_epsilon(const psimp_planes *planes, double epsilon);

/* The kinetic box margin (metres) that makes the box around `segments` cover the xy extent of
 * `cloud` (segments stop short of the scan border, whose outlines are dropped): `margin` itself
 * when positive (the user's choice), else 0 (the kinetic default) when the default 5% of the
 * diagonal already covers it, else the largest shortfall plus 1% of the diagonal plus 0.1. */
PSIMP_API double psimp_reconstruct_box_margin(const psimp_pointcloud *cloud, const psimp_segment_set *segments,
                                              double margin);

#ifdef __cplusplus
}
#endif
#endif /* POLYSIMP_H */

/* ######################################################################### */
/*                              IMPLEMENTATION                               */
/* ######################################################################### */
#if defined(POLYSIMP_IMPLEMENTATION) && !defined(PSIMP__IMPLEMENTATION_DONE)
#define PSIMP__IMPLEMENTATION_DONE

#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <float.h>
#include <assert.h>
#include <limits.h>
#ifndef POLYSIMP_NO_STDIO
#include <stdio.h>
#endif

#if defined(POLYSIMP_MALLOC) && defined(POLYSIMP_REALLOC) && defined(POLYSIMP_FREE)
/* all three given */
#elif !defined(POLYSIMP_MALLOC) && !defined(POLYSIMP_REALLOC) && !defined(POLYSIMP_FREE)
#define POLYSIMP_MALLOC(ctx, size) ((void)(ctx), malloc(size))
#define POLYSIMP_REALLOC(ctx, ptr, old_size, new_size) ((void)(ctx), (void)(old_size), realloc((ptr), (new_size)))
#define POLYSIMP_FREE(ctx, ptr, size) ((void)(ctx), (void)(size), free(ptr))
#else
#error "polysimp.h: define all of POLYSIMP_MALLOC, POLYSIMP_REALLOC and POLYSIMP_FREE, or none"
#endif
#ifndef POLYSIMP_ASSERT
#define POLYSIMP_ASSERT(x) assert(x)
#endif
#ifdef __FAST_MATH__
#error "polysimp.h: -ffast-math breaks the exact predicates and the eta bound; build without it"
#endif
#if DBL_MANT_DIG != 53
#error "polysimp.h needs IEEE-754 binary64 doubles"
#endif
#if defined(__clang__)
/* Contraction to FMA changes last bits and so determinism; GCC ignores this pragma and warns. */
#pragma STDC FP_CONTRACT OFF
#endif

#ifdef __cplusplus
#define PSIMP__CAST(T, x) (static_cast<T>(x))
#else
#define PSIMP__CAST(T, x) ((T)(x))
#endif

#if defined(__GNUC__) || defined(__clang__)
#define PSIMP__MAYBE_UNUSED __attribute__((unused))
#else
#define PSIMP__MAYBE_UNUSED
#endif

/* =========================================================================
 * >>core   Results, allocation, growable arrays, stable sort              [impl]
 * ========================================================================= */

PSIMP_API const char *psimp_result_string(psimp_result r)
{
    switch (r) {
#define PSIMP__RESULT_CASE(name, value, text) case name: return text;
        PSIMP__RESULT_LIST(PSIMP__RESULT_CASE)
#undef PSIMP__RESULT_CASE
    default: break;
    }
    return "unknown result code";
}

PSIMP_API const char *psimp_version_string(void) { return "0.1.0"; }

/* Checked size arithmetic: returns 0 on overflow (then *out is SIZE_MAX). */
PSIMP__MAYBE_UNUSED static int psimp__size_mul(size_t a, size_t b, size_t *out)
{
    if (a != 0 && b > SIZE_MAX / a) { *out = SIZE_MAX; return 0; }
    *out = a * b;
    return 1;
}
PSIMP__MAYBE_UNUSED static int psimp__size_add(size_t a, size_t b, size_t *out)
{
    if (b > SIZE_MAX - a) { *out = SIZE_MAX; return 0; }
    *out = a + b;
    return 1;
}

PSIMP__MAYBE_UNUSED static void *psimp__alloc(void *ctx, size_t size)
{
    (void)ctx;
    return size ? POLYSIMP_MALLOC(ctx, size) : NULL;
}
PSIMP__MAYBE_UNUSED static void *psimp__realloc(void *ctx, void *ptr, size_t old_size, size_t new_size)
{
    (void)ctx;
    (void)old_size;
    if (!ptr) return psimp__alloc(ctx, new_size);
    return POLYSIMP_REALLOC(ctx, ptr, old_size, new_size);
}
PSIMP__MAYBE_UNUSED static void psimp__free(void *ctx, void *ptr, size_t size)
{
    (void)ctx;
    (void)size;
    if (ptr) POLYSIMP_FREE(ctx, ptr, size);
}
/* count * elem bytes, NULL on overflow or failure; zero count gives NULL (not an error). */
PSIMP__MAYBE_UNUSED static void *psimp__alloc_array(void *ctx, size_t count, size_t elem)
{
    size_t bytes;
    if (!psimp__size_mul(count, elem, &bytes)) return NULL;
    return psimp__alloc(ctx, bytes);
}
PSIMP__MAYBE_UNUSED static void *psimp__calloc_array(void *ctx, size_t count, size_t elem)
{
    size_t bytes;
    void *p;
    if (!psimp__size_mul(count, elem, &bytes)) return NULL;
    p = psimp__alloc(ctx, bytes);
    if (p) memset(p, 0, bytes);
    return p;
}
/* Grows *ptr (capacity *cap elements of `elem` bytes) to hold at least `need` elements, by
 * doubling. Returns PSIMP_OK, PSIMP_ERR_TOO_LARGE or PSIMP_ERR_OUT_OF_MEMORY (*ptr untouched). */
PSIMP__MAYBE_UNUSED static psimp_result psimp__grow(void *ctx, void **ptr, size_t *cap, size_t need, size_t elem)
{
    size_t new_cap, old_bytes, new_bytes;
    void *p;
    if (need <= *cap) return PSIMP_OK;
    new_cap = *cap ? *cap : 16;
    while (new_cap < need) {
        if (new_cap > SIZE_MAX / 2) { new_cap = need; break; }
        new_cap *= 2;
    }
    if (!psimp__size_mul(new_cap, elem, &new_bytes)) return PSIMP_ERR_TOO_LARGE;
    old_bytes = *cap * elem;
    p = psimp__realloc(ctx, *ptr, old_bytes, new_bytes);
    if (!p) return PSIMP_ERR_OUT_OF_MEMORY;
    *ptr = p;
    *cap = new_cap;
    return PSIMP_OK;
}
#define PSIMP__GROW(ctx, arr, cap, need) \
    psimp__grow((ctx), (void **)(void *)&(arr), &(cap), (need), sizeof(*(arr)))

/* Stable merge sort with a context, so orderings never depend on pointers or on qsort's
 * unspecified tie order (determinism). `scratch` must hold count * elem bytes. */
typedef int (*psimp__cmp_fn)(const void *a, const void *b, void *ctx);
/* One element: constant sizes let the compiler inline the copy (a call per element of a
 * variable-size memcpy was a fifth of psimp_simplify's time). */
static void psimp__move(unsigned char *dst, const unsigned char *src, size_t elem)
{
    switch (elem) {
    case 4: memcpy(dst, src, 4); break;
    case 8: memcpy(dst, src, 8); break;
    case 12: memcpy(dst, src, 12); break;
    case 16: memcpy(dst, src, 16); break;
    case 24: memcpy(dst, src, 24); break;
    case 32: memcpy(dst, src, 32); break;
    default: memcpy(dst, src, elem); break;
    }
}

static void psimp__msort_rec(unsigned char *a, unsigned char *tmp, size_t n, size_t elem,
                             psimp__cmp_fn cmp, void *ctx)
{
    size_t half, i, j, k;
    if (n < 2) return;
    if (n <= 12) { /* insertion sort for short runs */
        for (i = 1; i < n; ++i) {
            psimp__move(tmp, a + i * elem, elem);
            j = i;
            while (j > 0 && cmp(a + (j - 1) * elem, tmp, ctx) > 0) {
                psimp__move(a + j * elem, a + (j - 1) * elem, elem);
                --j;
            }
            psimp__move(a + j * elem, tmp, elem);
        }
        return;
    }
    half = n / 2;
    psimp__msort_rec(a, tmp, half, elem, cmp, ctx);
    psimp__msort_rec(a + half * elem, tmp, n - half, elem, cmp, ctx);
    if (cmp(a + (half - 1) * elem, a + half * elem, ctx) <= 0) return;
    memcpy(tmp, a, n * elem);
    i = 0; j = half; k = 0;
    while (i < half && j < n) {
        if (cmp(tmp + j * elem, tmp + i * elem, ctx) < 0) psimp__move(a + (k++) * elem, tmp + (j++) * elem, elem);
        else psimp__move(a + (k++) * elem, tmp + (i++) * elem, elem);
    }
    if (i < half) memcpy(a + k * elem, tmp + i * elem, (half - i) * elem);
    /* the rest of the right run is in place already */
}
/* Sorts base[0..count) stably. Returns PSIMP_OK or PSIMP_ERR_OUT_OF_MEMORY (base unchanged). */
PSIMP__MAYBE_UNUSED static psimp_result psimp__sort(void *alloc_ctx, void *base, size_t count, size_t elem,
                                psimp__cmp_fn cmp, void *ctx)
{
    unsigned char *tmp;
    if (count < 2) return PSIMP_OK;
    tmp = PSIMP__CAST(unsigned char *, psimp__alloc_array(alloc_ctx, count, elem));
    if (!tmp) return PSIMP_ERR_OUT_OF_MEMORY;
    psimp__msort_rec(PSIMP__CAST(unsigned char *, base), tmp, count, elem, cmp, ctx);
    psimp__free(alloc_ctx, tmp, count * elem);
    return PSIMP_OK;
}

/* Sorts base[0..count) of records of elem bytes (a multiple of 8, a uint64_t key first) stably by
 * that key: the order psimp__sort gives with a u64 comparison, at a fraction of its cost (an LSD
 * radix sort on 11-bit digits, the digits that every key shares skipped). Returns PSIMP_OK or
 * PSIMP_ERR_OUT_OF_MEMORY (base unchanged). */
PSIMP__MAYBE_UNUSED static int psimp__cmp_u64_key(const void *a, const void *b, void *ctx)
{
    uint64_t x, y;
    memcpy(&x, a, 8); memcpy(&y, b, 8);
    (void)ctx;
    return (x > y) - (x < y);
}

PSIMP__MAYBE_UNUSED static psimp_result psimp__sort_u64(void *alloc_ctx, void *base, size_t count, size_t elem)
{
    size_t cnt[2048], i, d;
    uint64_t any = 0, all = ~(uint64_t)0, k;
    unsigned char *src = PSIMP__CAST(unsigned char *, base), *dst, *tmp;
    if (count < 64) return psimp__sort(alloc_ctx, base, count, elem, psimp__cmp_u64_key, NULL);
    tmp = PSIMP__CAST(unsigned char *, psimp__alloc_array(alloc_ctx, count, elem));
    if (!tmp) return PSIMP_ERR_OUT_OF_MEMORY;
    dst = tmp;
    for (i = 0; i < count; ++i) { memcpy(&k, src + i * elem, 8); any |= k; all &= k; }
    for (d = 0; d < 64; d += 11) {
        size_t sum = 0;
        unsigned char *t;
        if ((((any ^ all) >> d) & 2047u) == 0) continue; /* every key has this digit */
        memset(cnt, 0, sizeof(cnt));
        for (i = 0; i < count; ++i) { memcpy(&k, src + i * elem, 8); cnt[(k >> d) & 2047u]++; }
        for (i = 0; i < 2048; ++i) { size_t c = cnt[i]; cnt[i] = sum; sum += c; }
        for (i = 0; i < count; ++i) {
            memcpy(&k, src + i * elem, 8);
            psimp__move(dst + cnt[(k >> d) & 2047u]++ * elem, src + i * elem, elem);
        }
        t = src; src = dst; dst = t;
    }
    if (src != PSIMP__CAST(unsigned char *, base)) memcpy(base, src, count * elem);
    psimp__free(alloc_ctx, tmp, count * elem);
    return PSIMP_OK;
}

PSIMP__MAYBE_UNUSED static void psimp__diag_set(psimp_diag *diag, size_t line, size_t offset, const char *msg)
{
    size_t n;
    if (!diag) return;
    diag->line = line;
    diag->byte_offset = offset;
    n = strlen(msg);
    if (n >= sizeof(diag->message)) n = sizeof(diag->message) - 1;
    memcpy(diag->message, msg, n);
    diag->message[n] = '\0';
}

PSIMP__MAYBE_UNUSED static int psimp__isfinite(double x) { return x - x == 0.0; }

PSIMP_API void psimp_pointcloud_free(psimp_pointcloud *c)
{
    if (!c) return;
    psimp__free(c->alloc_ctx, c->xyz, c->count * 3 * sizeof(double));
    psimp__free(c->alloc_ctx, c->normals, c->count * 3 * sizeof(double));
    psimp__free(c->alloc_ctx, c->labels, c->count * sizeof(int32_t));
    psimp__free(c->alloc_ctx, c->classification, c->count);
    c->xyz = NULL; c->normals = NULL; c->labels = NULL; c->classification = NULL;
    c->count = 0;
}

PSIMP_API void psimp_mesh_free(psimp_mesh *m)
{
    if (!m) return;
    psimp__free(m->alloc_ctx, m->positions, m->vertex_count * 3 * sizeof(double));
    psimp__free(m->alloc_ctx, m->face_indices,
                m->face_offsets ? m->face_offsets[m->face_count] * sizeof(psimp_index) : 0);
    psimp__free(m->alloc_ctx, m->face_offsets, (m->face_count + 1) * sizeof(psimp_index));
    psimp__free(m->alloc_ctx, m->face_group, m->face_count * sizeof(psimp_index));
    psimp__free(m->alloc_ctx, m->groups, m->group_count * sizeof(psimp_mesh_group));
    m->positions = NULL; m->face_indices = NULL; m->face_offsets = NULL;
    m->face_group = NULL; m->groups = NULL;
    m->vertex_count = m->face_count = m->group_count = 0;
}

/* =========================================================================
 * >>geom2   Homogeneous 2D lines and points                               [impl]
 * ========================================================================= */

PSIMP_API psimp_line2 psimp_line2_normalize(psimp_line2 l)
{
    double n = sqrt(l.a * l.a + l.b * l.b);
    psimp_line2 r = {0.0, 0.0, 0.0};
    if (n > 0.0 && psimp__isfinite(n)) { r.a = l.a / n; r.b = l.b / n; r.c = l.c / n; }
    return r;
}

PSIMP_API psimp_line2 psimp_line2_join(psimp_vec2 p, psimp_vec2 q)
{
    /* (p, 1) x (q, 1); direction q - p = (b, -a) */
    psimp_line2 l;
    l.a = p.y - q.y;
    l.b = q.x - p.x;
    l.c = p.x * q.y - p.y * q.x;
    return psimp_line2_normalize(l);
}

PSIMP_API psimp_point2 psimp_line2_meet(psimp_line2 l1, psimp_line2 l2)
{
    psimp_point2 p;
    p.x = l1.b * l2.c - l1.c * l2.b;
    p.y = l1.c * l2.a - l1.a * l2.c;
    p.w = l1.a * l2.b - l1.b * l2.a;
    return p;
}

PSIMP_API double psimp_line2_det(psimp_line2 li, psimp_line2 lj, psimp_line2 lk)
{
    psimp_point2 p = psimp_line2_meet(li, lj);
    return p.x * lk.a + p.y * lk.b + p.w * lk.c;
}

PSIMP_API double psimp_line2_dot2d(psimp_line2 l1, psimp_line2 l2) { return l1.a * l2.a + l1.b * l2.b; }

PSIMP_API double psimp_line2_angle(psimp_line2 l1, psimp_line2 l2)
{
    double s = fabs(l1.a * l2.b - l1.b * l2.a), c = fabs(l1.a * l2.a + l1.b * l2.b);
    return atan2(s, c);
}

PSIMP_API double psimp_line2_distance(psimp_line2 l, psimp_vec2 p) { return l.a * p.x + l.b * p.y + l.c; }

PSIMP_API int psimp_point2_euclid(psimp_point2 p, psimp_vec2 *out)
{
    if (p.w == 0.0) return 0;
    out->x = p.x / p.w;
    out->y = p.y / p.w;
    return psimp__isfinite(out->x) && psimp__isfinite(out->y);
}

PSIMP_API psimp_line2 psimp_point2_join(psimp_point2 p, psimp_point2 q)
{
    psimp_line2 l;
    l.a = p.y * q.w - p.w * q.y;
    l.b = p.w * q.x - p.x * q.w;
    l.c = p.x * q.y - p.y * q.x;
    return l;
}

PSIMP_API psimp_vec2 psimp_frame_to_world(const psimp_frame *f, psimp_vec2 p)
{
    psimp_vec2 r;
    r.x = f->cx + f->scale * p.x;
    r.y = f->cy + f->scale * p.y;
    return r;
}
PSIMP_API psimp_vec2 psimp_frame_from_world(const psimp_frame *f, psimp_vec2 p)
{
    psimp_vec2 r;
    r.x = (p.x - f->cx) / f->scale;
    r.y = (p.y - f->cy) / f->scale;
    return r;
}
PSIMP_API psimp_line2 psimp_frame_line_to_world(const psimp_frame *f, psimp_line2 l)
{
    /* a u + b v + c = 0 with u = (x - cx) / s: a x + b y + (c s - a cx - b cy) = 0 */
    psimp_line2 r;
    r.a = l.a;
    r.b = l.b;
    r.c = l.c * f->scale - l.a * f->cx - l.b * f->cy;
    return r;
}
PSIMP_API psimp_line2 psimp_frame_line_from_world(const psimp_frame *f, psimp_line2 l)
{
    psimp_line2 r;
    r.a = l.a;
    r.b = l.b;
    r.c = (l.c + l.a * f->cx + l.b * f->cy) / f->scale;
    return r;
}

/* =========================================================================
 * >>exact   Exact orientation predicates (floating-point expansions)      [impl]
 * =========================================================================
 * Expansions are arrays of non-overlapping doubles, increasing magnitude, zeros eliminated; their
 * sign is the sign of the last component. Each predicate evaluates in plain doubles with a forward
 * error bound first and only falls back to expansions when the estimate is too close to zero.
 * Buffer sizes below are the worst-case component counts of each product. */

#define PSIMP__EXACT_EPS (1.1102230246251565e-16) /* 2^-53 */

static void psimp__exact_two_sum(double a, double b, double *x, double *y)
{
    double bv, av;
    *x = a + b;
    bv = *x - a;
    av = *x - bv;
    *y = (a - av) + (b - bv);
}
static void psimp__exact_split(double a, double *hi, double *lo)
{
    double c = 134217729.0 * a; /* 2^27 + 1 */
    double abig = c - a;
    *hi = c - abig;
    *lo = a - *hi;
}
static void psimp__exact_two_product(double a, double b, double *x, double *y)
{
    double ahi, alo, bhi, blo, e1, e2, e3;
    *x = a * b;
    psimp__exact_split(a, &ahi, &alo);
    psimp__exact_split(b, &bhi, &blo);
    e1 = *x - ahi * bhi;
    e2 = e1 - alo * bhi;
    e3 = e2 - ahi * blo;
    *y = alo * blo - e3;
}
/* h = e + b; returns the length of h (at most elen + 1). h may not alias e. */
static int psimp__exact_grow(int elen, const double *e, double b, double *h)
{
    double q = b, hh;
    int i, n = 0;
    for (i = 0; i < elen; ++i) {
        psimp__exact_two_sum(q, e[i], &q, &hh);
        if (hh != 0.0) h[n++] = hh;
    }
    if (q != 0.0 || n == 0) h[n++] = q;
    return n;
}
/* h = e + f by repeated growth (Shewchuk's expansion_sum); lengths are small here. h holds
 * elen + flen doubles; tmp the same. */
static int psimp__exact_sum(int elen, const double *e, int flen, const double *f, double *h, double *tmp)
{
    int i, n = elen;
    memcpy(h, e, (size_t)elen * sizeof(double));
    for (i = 0; i < flen; ++i) {
        n = psimp__exact_grow(n, h, f[i], tmp);
        memcpy(h, tmp, (size_t)n * sizeof(double));
    }
    return n;
}
/* h = e * b; h holds 2 elen doubles. */
static int psimp__exact_scale(int elen, const double *e, double b, double *h)
{
    double q, hh, p1, p0, s;
    int i, n = 0;
    if (elen == 0) { h[0] = 0.0; return 1; }
    psimp__exact_two_product(e[0], b, &q, &hh);
    if (hh != 0.0) h[n++] = hh;
    for (i = 1; i < elen; ++i) {
        psimp__exact_two_product(e[i], b, &p1, &p0);
        psimp__exact_two_sum(q, p0, &s, &hh);
        if (hh != 0.0) h[n++] = hh;
        psimp__exact_two_sum(p1, s, &q, &hh);
        if (hh != 0.0) h[n++] = hh;
    }
    if (q != 0.0 || n == 0) h[n++] = q;
    return n;
}
/* h = e * f; h holds 2 elen flen doubles (elen <= 32, result at most 256 here). */
static int psimp__exact_mul(int elen, const double *e, int flen, const double *f, double *h)
{
    double part[64], acc[256], tmp[256];
    int j, n = 1, m;
    acc[0] = 0.0;
    for (j = 0; j < flen; ++j) {
        m = psimp__exact_scale(elen, e, f[j], part);
        n = psimp__exact_sum(n, acc, m, part, h, tmp);
        memcpy(acc, h, (size_t)n * sizeof(double));
    }
    memcpy(h, acc, (size_t)n * sizeof(double));
    return n;
}
static int psimp__exact_negate(int n, double *e)
{
    int i;
    for (i = 0; i < n; ++i) e[i] = -e[i];
    return n;
}
static int psimp__exact_sign(int n, const double *e)
{
    double v = n > 0 ? e[n - 1] : 0.0;
    return v > 0.0 ? 1 : (v < 0.0 ? -1 : 0);
}
/* a - b as an expansion of at most two components. */
static int psimp__exact_diff(double a, double b, double *h)
{
    double x, y;
    psimp__exact_two_sum(a, -b, &x, &y);
    if (y != 0.0) { h[0] = y; h[1] = x; return 2; }
    h[0] = x;
    return 1;
}
/* a b - c d as an expansion (at most 4 components). */
static int psimp__exact_cross2(double a, double b, double c, double d, double *h)
{
    double p[2], q[2], tmp[4];
    psimp__exact_two_product(a, b, &p[1], &p[0]);
    psimp__exact_two_product(-c, d, &q[1], &q[0]);
    return psimp__exact_sum(2, p, 2, q, h, tmp);
}
/* ex my - ey mx with ex, ey expansions of at most 2 components (result at most 8). */
static int psimp__exact_cross_e(int exn, const double *ex, int eyn, const double *ey, double mx, double my,
                                double *h)
{
    double a[4], b[4], tmp[8];
    int an = psimp__exact_scale(exn, ex, my, a);
    int bn = psimp__exact_scale(eyn, ey, -mx, b);
    return psimp__exact_sum(an, a, bn, b, h, tmp);
}

PSIMP_API double psimp_exact_snap(double x)
{
    return floor(x * 1099511627776.0 + 0.5) * PSIMP_EXACT_GRID;
}

PSIMP_API int psimp_exact_cross_sign(psimp_vec2 u, psimp_vec2 v)
{
    double l = u.x * v.y, r = u.y * v.x, det = l - r, h[4];
    double bound = 3.0 * PSIMP__EXACT_EPS * (fabs(l) + fabs(r));
    if (det > bound) return 1;
    if (-det > bound) return -1;
    return psimp__exact_sign(psimp__exact_cross2(u.x, v.y, u.y, v.x, h), h);
}

PSIMP_API int psimp_orient2d(psimp_vec2 p, psimp_vec2 q, psimp_vec2 r)
{
    double l = (q.x - p.x) * (r.y - p.y), rr = (q.y - p.y) * (r.x - p.x), det = l - rr;
    double bound = (3.0 + 16.0 * PSIMP__EXACT_EPS) * PSIMP__EXACT_EPS * (fabs(l) + fabs(rr));
    double t[6][2], acc[12], h[12], tmp[12];
    int i, n;
    if (det > bound) return 1;
    if (-det > bound) return -1;
    /* det = px qy - px ry - py qx + py rx + qx ry - qy rx, six exact products */
    psimp__exact_two_product(p.x, q.y, &t[0][1], &t[0][0]);
    psimp__exact_two_product(-p.x, r.y, &t[1][1], &t[1][0]);
    psimp__exact_two_product(-p.y, q.x, &t[2][1], &t[2][0]);
    psimp__exact_two_product(p.y, r.x, &t[3][1], &t[3][0]);
    psimp__exact_two_product(q.x, r.y, &t[4][1], &t[4][0]);
    psimp__exact_two_product(-q.y, r.x, &t[5][1], &t[5][0]);
    acc[0] = t[0][0]; acc[1] = t[0][1]; n = 2;
    for (i = 1; i < 6; ++i) {
        n = psimp__exact_sum(n, acc, 2, t[i], h, tmp);
        memcpy(acc, h, (size_t)n * sizeof(double));
    }
    return psimp__exact_sign(n, acc);
}

PSIMP_API int psimp_exact_angle_compare(psimp_vec2 u, psimp_vec2 v)
{
    /* half 0: angle in [0, pi), half 1: [pi, 2 pi) */
    int hu = (u.y < 0.0 || (u.y == 0.0 && u.x < 0.0));
    int hv = (v.y < 0.0 || (v.y == 0.0 && v.x < 0.0));
    if (hu != hv) return hu < hv ? -1 : 1;
    return -psimp_exact_cross_sign(u, v); /* cross > 0: v is counter-clockwise of u, u first */
}

/* Exact sign of cross(d, m) and its expansion. */
static int psimp__exact_denominator(psimp_vec2 d, psimp_vec2 m, double *h, int *n)
{
    *n = psimp__exact_cross2(d.x, m.y, d.y, m.x, h);
    return psimp__exact_sign(*n, h);
}

PSIMP_API int psimp_exact_line_order(psimp_vec2 p, psimp_vec2 d, psimp_vec2 c1, psimp_vec2 m1,
                                     psimp_vec2 c2, psimp_vec2 m2)
{
    double ex1 = c1.x - p.x, ey1 = c1.y - p.y, ex2 = c2.x - p.x, ey2 = c2.y - p.y;
    double n1 = ex1 * m1.y - ey1 * m1.x, n2 = ex2 * m2.y - ey2 * m2.x;
    double D1 = d.x * m1.y - d.y * m1.x, D2 = d.x * m2.y - d.y * m2.x;
    double N1 = fabs(ex1 * m1.y) + fabs(ey1 * m1.x), N2 = fabs(ex2 * m2.y) + fabs(ey2 * m2.x);
    double A1 = fabs(d.x * m1.y) + fabs(d.y * m1.x), A2 = fabs(d.x * m2.y) + fabs(d.y * m2.x);
    double det = n1 * D2 - n2 * D1, bound = 16.0 * PSIMP__EXACT_EPS * (N1 * A2 + N2 * A1);
    double dd1[4], dd2[4], e1x[2], e1y[2], e2x[2], e2y[2], nn1[8], nn2[8], a[64], b[64], h[128], tmp[128];
    int s1, s2, dn1, dn2, k1x, k1y, k2x, k2y, nl1, nl2, an, bn, hn;
    s1 = D1 > 4.0 * PSIMP__EXACT_EPS * A1 ? 1 : (-D1 > 4.0 * PSIMP__EXACT_EPS * A1 ? -1 : 2);
    s2 = D2 > 4.0 * PSIMP__EXACT_EPS * A2 ? 1 : (-D2 > 4.0 * PSIMP__EXACT_EPS * A2 ? -1 : 2);
    if (s1 != 2 && s2 != 2) {
        if (det > bound) return s1 * s2;
        if (-det > bound) return -s1 * s2;
    }
    s1 = psimp__exact_denominator(d, m1, dd1, &dn1);
    s2 = psimp__exact_denominator(d, m2, dd2, &dn2);
    if (s1 == 0 || s2 == 0) return 0;
    k1x = psimp__exact_diff(c1.x, p.x, e1x); k1y = psimp__exact_diff(c1.y, p.y, e1y);
    k2x = psimp__exact_diff(c2.x, p.x, e2x); k2y = psimp__exact_diff(c2.y, p.y, e2y);
    nl1 = psimp__exact_cross_e(k1x, e1x, k1y, e1y, m1.x, m1.y, nn1);
    nl2 = psimp__exact_cross_e(k2x, e2x, k2y, e2y, m2.x, m2.y, nn2);
    an = psimp__exact_mul(nl1, nn1, dn2, dd2, a);
    bn = psimp__exact_negate(psimp__exact_mul(nl2, nn2, dn1, dd1, b), b);
    hn = psimp__exact_sum(an, a, bn, b, h, tmp);
    return psimp__exact_sign(hn, h) * s1 * s2;
}

/* The line (a, b, c) = (p, 1) x (q, 1) as expansions: a, b of 2 components, c of 4. */
static void psimp__exact_line_of(psimp_vec2 p, psimp_vec2 q, double *a, int *an, double *b, int *bn,
                                 double *c, int *cn)
{
    *an = psimp__exact_diff(p.y, q.y, a);
    *bn = psimp__exact_diff(q.x, p.x, b);
    *cn = psimp__exact_cross2(p.x, q.y, p.y, q.x, c);
}
/* e f - g h for expansions (sizes: e f and g h at most 64 each). */
static int psimp__exact_minor(int en, const double *e, int fn, const double *f, int gn, const double *g,
                              int hn, const double *h, double *out)
{
    double x[64], y[64], tmp[128];
    int xn = psimp__exact_mul(en, e, fn, f, x);
    int yn = psimp__exact_negate(psimp__exact_mul(gn, g, hn, h, y), y);
    return psimp__exact_sum(xn, x, yn, y, out, tmp);
}

PSIMP_API int psimp_exact_line_det_sign(psimp_vec2 p1, psimp_vec2 q1, psimp_vec2 p2, psimp_vec2 q2,
                                        psimp_vec2 p3, psimp_vec2 q3)
{
    double a1[2], b1[2], c1[4], a2[2], b2[2], c2[4], a3[2], b3[2], c3[4];
    double m1[32], m2[32], m3[32], t1[128], t2[128], t3[256], s[256], u[512], tmp[512];
    int a1n, b1n, c1n, a2n, b2n, c2n, a3n, b3n, c3n, m1n, m2n, m3n, t1n, t2n, t3n, sn, un;
    psimp__exact_line_of(p1, q1, a1, &a1n, b1, &b1n, c1, &c1n);
    psimp__exact_line_of(p2, q2, a2, &a2n, b2, &b2n, c2, &c2n);
    psimp__exact_line_of(p3, q3, a3, &a3n, b3, &b3n, c3, &c3n);
    /* det = a1 (b2 c3 - b3 c2) - b1 (a2 c3 - a3 c2) + c1 (a2 b3 - a3 b2) */
    m1n = psimp__exact_minor(b2n, b2, c3n, c3, b3n, b3, c2n, c2, m1);
    m2n = psimp__exact_minor(a2n, a2, c3n, c3, a3n, a3, c2n, c2, m2);
    m3n = psimp__exact_minor(a2n, a2, b3n, b3, a3n, a3, b2n, b2, m3);
    t1n = psimp__exact_mul(m1n, m1, a1n, a1, t1);
    t2n = psimp__exact_negate(psimp__exact_mul(m2n, m2, b1n, b1, t2), t2);
    t3n = psimp__exact_mul(m3n, m3, c1n, c1, t3);
    sn = psimp__exact_sum(t1n, t1, t2n, t2, s, tmp);
    un = psimp__exact_sum(sn, s, t3n, t3, u, tmp);
    return psimp__exact_sign(un, u);
}

/* =========================================================================
 * >>partition   The partition structure, its frame and its validator     [impl]
 * ========================================================================= */

PSIMP_API void psimp_partition_free(psimp_partition *p)
{
    void *ctx;
    if (!p) return;
    ctx = p->alloc_ctx;
    psimp__free(ctx, p->lines, p->line_count * sizeof(*p->lines));
    psimp__free(ctx, p->vertices, p->vertex_count * sizeof(*p->vertices));
    psimp__free(ctx, p->halfedges, p->halfedge_count * sizeof(*p->halfedges));
    psimp__free(ctx, p->faces, p->face_count * sizeof(*p->faces));
    psimp__free(ctx, p->segments, p->segment_count * sizeof(*p->segments));
    psimp__free(ctx, p->line_segments, p->line_segment_count * sizeof(*p->line_segments));
    memset(p, 0, sizeof(*p));
    p->alloc_ctx = ctx;
}

/* Copies n elements of `elem` bytes into a new block; *out stays NULL when n == 0. */
static psimp_result psimp__partition_dup(void *ctx, const void *src, size_t n, size_t elem, void **out)
{
    *out = NULL;
    if (n == 0) return PSIMP_OK;
    if (!src) return PSIMP_ERR_INVALID_ARGUMENT;
    *out = psimp__alloc_array(ctx, n, elem);
    if (!*out) return PSIMP_ERR_OUT_OF_MEMORY;
    memcpy(*out, src, n * elem);
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_partition_copy(const psimp_partition *p, psimp_partition *out)
{
    psimp_result r = PSIMP_OK;
    void *ctx;
    void *blocks[6];
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    ctx = p->alloc_ctx;
    memset(blocks, 0, sizeof(blocks));
    *out = *p;
    out->lines = NULL; out->vertices = NULL; out->halfedges = NULL;
    out->faces = NULL; out->segments = NULL; out->line_segments = NULL;
    if ((r = psimp__partition_dup(ctx, p->lines, p->line_count, sizeof(*p->lines), &blocks[0])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->vertices, p->vertex_count, sizeof(*p->vertices), &blocks[1])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->halfedges, p->halfedge_count, sizeof(*p->halfedges), &blocks[2])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->faces, p->face_count, sizeof(*p->faces), &blocks[3])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->segments, p->segment_count, sizeof(*p->segments), &blocks[4])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->line_segments, p->line_segment_count, sizeof(*p->line_segments), &blocks[5])) != PSIMP_OK) {
        psimp__free(ctx, blocks[0], p->line_count * sizeof(*p->lines));
        psimp__free(ctx, blocks[1], p->vertex_count * sizeof(*p->vertices));
        psimp__free(ctx, blocks[2], p->halfedge_count * sizeof(*p->halfedges));
        psimp__free(ctx, blocks[3], p->face_count * sizeof(*p->faces));
        psimp__free(ctx, blocks[4], p->segment_count * sizeof(*p->segments));
        psimp__free(ctx, blocks[5], p->line_segment_count * sizeof(*p->line_segments));
        memset(out, 0, sizeof(*out));
        return r;
    }
    out->lines = PSIMP__CAST(psimp_partition_line *, blocks[0]);
    out->vertices = PSIMP__CAST(psimp_partition_vertex *, blocks[1]);
    out->halfedges = PSIMP__CAST(psimp_partition_halfedge *, blocks[2]);
    out->faces = PSIMP__CAST(psimp_partition_face *, blocks[3]);
    out->segments = PSIMP__CAST(psimp_segment2 *, blocks[4]);
    out->line_segments = PSIMP__CAST(psimp_index *, blocks[5]);
    return PSIMP_OK;
}

PSIMP_API size_t psimp_partition_edge_count(const psimp_partition *p)
{
    size_t h, n = 0;
    if (!p) return 0;
    for (h = 0; h < p->halfedge_count; ++h)
        if (p->halfedges[h].twin == PSIMP_NONE || p->halfedges[h].twin > h) ++n;
    return n;
}

PSIMP_API psimp_vec2 psimp_partition_vertex_world(const psimp_partition *p, psimp_index v)
{
    psimp_vec2 q;
    q.x = p->vertices[v].x;
    q.y = p->vertices[v].y;
    return psimp_frame_to_world(&p->frame, q);
}

/* The half-edge after h in its face. */
static psimp_index psimp__partition_next(const psimp_partition *p, psimp_index h)
{
    const psimp_partition_face *f = &p->faces[p->halfedges[h].face];
    return (h + 1 < f->first + f->count) ? h + 1 : f->first;
}

/* Rounding error of vertex v's stored position (normalized units): the intersection of its two
 * lines, which is off each line by about 1e-16 / |sin| of their angle (an intersection of near
 * parallel lines is badly conditioned); the angle checks allow it over an edge's length. Capped
 * for lines closer than 1e-6 rad to parallel. */
static double psimp__partition_vertex_error(const psimp_partition *p, psimp_index v)
{
    const psimp_partition_vertex *o = &p->vertices[v];
    psimp_line2 a = p->lines[o->line0].line, b = p->lines[o->line1].line;
    double s = fabs(a.a * b.b - a.b * b.a);
    return 0.5e-15 / (s >= 1.0 ? 1.0 : s > 1e-6 ? s : 1e-6);
}

static double psimp__partition_face_area_normalized(const psimp_partition *p, psimp_index f)
{
    /* relative to the first vertex: tiny faces far from the origin keep their sign */
    const psimp_partition_face *fc = &p->faces[f];
    const psimp_partition_vertex *o = &p->vertices[p->halfedges[fc->first].origin];
    double a = 0.0;
    psimp_index k;
    for (k = 1; k + 1 < fc->count; ++k) {
        const psimp_partition_vertex *u = &p->vertices[p->halfedges[fc->first + k].origin];
        const psimp_partition_vertex *w = &p->vertices[p->halfedges[fc->first + k + 1].origin];
        a += (u->x - o->x) * (w->y - o->y) - (w->x - o->x) * (u->y - o->y);
    }
    return 0.5 * a;
}

PSIMP_API double psimp_partition_face_area(const psimp_partition *p, psimp_index f)
{
    return psimp__partition_face_area_normalized(p, f) * p->frame.scale * p->frame.scale;
}

/* Sorted, unique (vertex << 32 | line) incidences: every line that has an edge ending at the
 * vertex. A vertex's lines are a contiguous run. */
static psimp_result psimp__partition_incidences(const psimp_partition *p, uint64_t **out, size_t *out_count)
{
    size_t h, n = 0, m, i;
    uint64_t *a;
    psimp_result r;
    *out = NULL;
    *out_count = 0;
    if (!psimp__size_mul(p->halfedge_count, 2, &m)) return PSIMP_ERR_TOO_LARGE;
    if (m == 0) return PSIMP_OK;
    a = PSIMP__CAST(uint64_t *, psimp__alloc_array(p->alloc_ctx, m, sizeof(uint64_t)));
    if (!a) return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < p->halfedge_count; ++h) {
        uint64_t line = p->halfedges[h].line;
        a[n++] = ((uint64_t)p->halfedges[h].origin << 32) | line;
        a[n++] = ((uint64_t)p->halfedges[psimp__partition_next(p, (psimp_index)h)].origin << 32) | line;
    }
    r = psimp__sort_u64(p->alloc_ctx, a, n, sizeof(uint64_t));
    if (r != PSIMP_OK) { psimp__free(p->alloc_ctx, a, m * sizeof(uint64_t)); return r; }
    for (i = 0, m = 0; i < n; ++i)
        if (m == 0 || a[i] != a[m - 1]) a[m++] = a[i];
    *out = a;
    *out_count = m;
    return PSIMP_OK;
}

/* Sorted (line_i << 32 | line_j), i < j, for every pair of lines meeting at a vertex; the same
 * pair twice means two lines share two vertices. Free with *out_cap elements. */
static psimp_result psimp__partition_line_pairs(const psimp_partition *p, const uint64_t *inc, size_t n,
                                                uint64_t **out, size_t *out_count, size_t *out_cap)
{
    size_t i, j, k, l, count = 0, cap = 0;
    uint64_t *pairs = NULL;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < n && r == PSIMP_OK; i = j) {
        for (j = i + 1; j < n && (inc[j] >> 32) == (inc[i] >> 32); ++j) {}
        for (k = i; k < j && r == PSIMP_OK; ++k)
            for (l = k + 1; l < j; ++l) {
                if ((r = PSIMP__GROW(p->alloc_ctx, pairs, cap, count + 1)) != PSIMP_OK) break;
                pairs[count++] = ((inc[k] & 0xFFFFFFFFu) << 32) | (inc[l] & 0xFFFFFFFFu);
            }
    }
    if (r == PSIMP_OK)
        r = psimp__sort_u64(p->alloc_ctx, pairs, count, sizeof(uint64_t));
    if (r != PSIMP_OK) {
        psimp__free(p->alloc_ctx, pairs, cap * sizeof(uint64_t));
        pairs = NULL;
        count = cap = 0;
    }
    *out = pairs;
    *out_count = count;
    *out_cap = cap;
    return r;
}

/* Box lines are scaffolding, not scene structure: pairs involving one are not counted. */
PSIMP_API size_t psimp_partition_count_orthogonal(const psimp_partition *p, double tol_degrees)
{
    uint64_t *inc = NULL, *pairs = NULL;
    size_t n_inc = 0, n_pairs = 0, cap_pairs = 0, i, count = 0;
    double s = sin(tol_degrees * 3.14159265358979323846 / 180.0);
    if (!p || p->halfedge_count == 0) return 0;
    if (psimp__partition_incidences(p, &inc, &n_inc) != PSIMP_OK) return 0;
    if (psimp__partition_line_pairs(p, inc, n_inc, &pairs, &n_pairs, &cap_pairs) == PSIMP_OK) {
        for (i = 0; i < n_pairs; ++i) {
            psimp_index a = (psimp_index)(pairs[i] >> 32), b = (psimp_index)(pairs[i] & 0xFFFFFFFFu);
            if (i > 0 && pairs[i] == pairs[i - 1]) continue;
            if (p->lines[a].is_boundary || p->lines[b].is_boundary) continue;
            if (fabs(psimp_line2_dot2d(p->lines[a].line, p->lines[b].line)) <= s) ++count;
        }
    }
    psimp__free(p->alloc_ctx, pairs, cap_pairs * sizeof(uint64_t));
    psimp__free(p->alloc_ctx, inc, p->halfedge_count * 2 * sizeof(uint64_t));
    return count;
}

PSIMP_API void psimp_partition_free_array(const psimp_partition *p, void *array, size_t bytes)
{
    psimp__free(p ? p->alloc_ctx : NULL, array, bytes);
}

PSIMP_API psimp_result psimp_partition_edges_world(const psimp_partition *p, psimp_segment2 **out_segments,
                                                   size_t *out_count)
{
    size_t h, n, k = 0;
    psimp_segment2 *s;
    if (!out_segments || !out_count) return PSIMP_ERR_INVALID_ARGUMENT;
    *out_segments = NULL;
    *out_count = 0;
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    n = psimp_partition_edge_count(p);
    if (n == 0) return PSIMP_OK;
    s = PSIMP__CAST(psimp_segment2 *, psimp__alloc_array(p->alloc_ctx, n, sizeof(psimp_segment2)));
    if (!s) return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_vec2 a, b;
        if (p->halfedges[h].twin != PSIMP_NONE && p->halfedges[h].twin < h) continue;
        a = psimp_partition_vertex_world(p, p->halfedges[h].origin);
        b = psimp_partition_vertex_world(p, p->halfedges[psimp__partition_next(p, (psimp_index)h)].origin);
        s[k].x0 = a.x; s[k].y0 = a.y; s[k].x1 = b.x; s[k].y1 = b.y;
        ++k;
    }
    *out_segments = s;
    *out_count = k;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_partition_to_mesh(const psimp_partition *p, double z, psimp_mesh *out)
{
    size_t v, h;
    void *ctx;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    ctx = p->alloc_ctx;
    out->alloc_ctx = ctx;
    out->positions = PSIMP__CAST(double *, psimp__alloc_array(ctx, p->vertex_count, 3 * sizeof(double)));
    out->face_offsets = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, p->face_count + 1, sizeof(psimp_index)));
    out->face_indices = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, p->halfedge_count, sizeof(psimp_index)));
    if ((p->vertex_count && !out->positions) || !out->face_offsets || (p->halfedge_count && !out->face_indices)) {
        psimp__free(ctx, out->positions, p->vertex_count * 3 * sizeof(double));
        psimp__free(ctx, out->face_offsets, (p->face_count + 1) * sizeof(psimp_index));
        psimp__free(ctx, out->face_indices, p->halfedge_count * sizeof(psimp_index));
        memset(out, 0, sizeof(*out));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    out->vertex_count = p->vertex_count;
    out->face_count = p->face_count;
    for (v = 0; v < p->vertex_count; ++v) {
        psimp_vec2 w = psimp_partition_vertex_world(p, (psimp_index)v);
        out->positions[3 * v] = w.x;
        out->positions[3 * v + 1] = w.y;
        out->positions[3 * v + 2] = z;
    }
    for (v = 0, h = 0; v < p->face_count; ++v) {
        psimp_index k;
        out->face_offsets[v] = (psimp_index)h;
        for (k = 0; k < p->faces[v].count; ++k) out->face_indices[h++] = p->halfedges[p->faces[v].first + k].origin;
    }
    out->face_offsets[p->face_count] = (psimp_index)h;
    return PSIMP_OK;
}

/* ---- validator ---------------------------------------------------------- */

#define PSIMP__CHECK_FAIL(...) do { \
        if (diag) { snprintf(diag->message, sizeof(diag->message), __VA_ARGS__); } \
        r = PSIMP_ERR_INTERNAL; goto done; } while (0)

#ifdef POLYSIMP_NO_STDIO
#undef PSIMP__CHECK_FAIL
#define PSIMP__CHECK_FAIL(...) do { psimp__diag_set(diag, 0, 0, "partition invariant violated"); \
        r = PSIMP_ERR_INTERNAL; goto done; } while (0)
#endif

/* Indices, lines and vertices: everything the geometric checks below rely on. */
static psimp_result psimp__partition_check_indices(const psimp_partition *p, double tol, psimp_diag *diag)
{
    psimp_result r = PSIMP_OK;
    size_t i, total = 0;
    if ((p->line_count && !p->lines) || (p->vertex_count && !p->vertices) ||
        (p->halfedge_count && !p->halfedges) || (p->face_count && !p->faces) ||
        (p->segment_count && !p->segments) || (p->line_segment_count && !p->line_segments))
        PSIMP__CHECK_FAIL("an array is NULL with a non-zero count");
    if (p->line_count >= PSIMP_NONE || p->vertex_count >= PSIMP_NONE || p->halfedge_count >= PSIMP_NONE ||
        p->face_count >= PSIMP_NONE)
        PSIMP__CHECK_FAIL("more elements than 32-bit indices can address");
    if (!(p->frame.scale > 0.0) || !psimp__isfinite(p->frame.scale) || !psimp__isfinite(p->frame.cx) ||
        !psimp__isfinite(p->frame.cy))
        PSIMP__CHECK_FAIL("frame is not a finite similarity");
    for (i = 0; i < p->line_count; ++i) {
        const psimp_partition_line *l = &p->lines[i];
        double n2 = l->line.a * l->line.a + l->line.b * l->line.b;
        if (!psimp__isfinite(l->line.c) || !(fabs(n2 - 1.0) <= 1e-9))
            PSIMP__CHECK_FAIL("line %lu is not finite and normalized (a^2 + b^2 = %.17g)", (unsigned long)i, n2);
        if ((size_t)l->segment_first + l->segment_count > p->line_segment_count)
            PSIMP__CHECK_FAIL("line %lu: segment range out of bounds", (unsigned long)i);
    }
    for (i = 0; i < p->line_segment_count; ++i)
        if (p->line_segments[i] >= p->segment_count)
            PSIMP__CHECK_FAIL("line_segments[%lu] names segment %lu of %lu", (unsigned long)i,
                              (unsigned long)p->line_segments[i], (unsigned long)p->segment_count);
    for (i = 0; i < p->vertex_count; ++i) {
        const psimp_partition_vertex *v = &p->vertices[i];
        psimp_vec2 q;
        if (!psimp__isfinite(v->x) || !psimp__isfinite(v->y))
            PSIMP__CHECK_FAIL("vertex %lu is not finite", (unsigned long)i);
        if (v->line0 >= p->line_count || v->line1 >= p->line_count || v->line0 == v->line1)
            PSIMP__CHECK_FAIL("vertex %lu: defining lines %lu, %lu invalid", (unsigned long)i,
                              (unsigned long)v->line0, (unsigned long)v->line1);
        q.x = v->x; q.y = v->y;
        if (!(fabs(psimp_line2_distance(p->lines[v->line0].line, q)) <= tol) ||
            !(fabs(psimp_line2_distance(p->lines[v->line1].line, q)) <= tol))
            PSIMP__CHECK_FAIL("vertex %lu is not on both its lines (%.3g, %.3g)", (unsigned long)i,
                              psimp_line2_distance(p->lines[v->line0].line, q),
                              psimp_line2_distance(p->lines[v->line1].line, q));
    }
    for (i = 0; i < p->face_count; ++i) {
        const psimp_partition_face *f = &p->faces[i];
        size_t k;
        if (f->count < 3 || (size_t)f->first + f->count > p->halfedge_count)
            PSIMP__CHECK_FAIL("face %lu: half-edge range [%lu, +%lu) invalid", (unsigned long)i,
                              (unsigned long)f->first, (unsigned long)f->count);
        for (k = f->first; k < (size_t)f->first + f->count; ++k)
            if (p->halfedges[k].face != i)
                PSIMP__CHECK_FAIL("half-edge %lu in face %lu says face %lu", (unsigned long)k,
                                  (unsigned long)i, (unsigned long)p->halfedges[k].face);
        total += f->count;
    }
    if (total != p->halfedge_count)
        PSIMP__CHECK_FAIL("faces hold %lu half-edges, the partition %lu", (unsigned long)total,
                          (unsigned long)p->halfedge_count);
    for (i = 0; i < p->halfedge_count; ++i) {
        const psimp_partition_halfedge *h = &p->halfedges[i];
        if (h->origin >= p->vertex_count || h->line >= p->line_count ||
            (h->twin != PSIMP_NONE && h->twin >= p->halfedge_count))
            PSIMP__CHECK_FAIL("half-edge %lu has an index out of range", (unsigned long)i);
    }
done:
    return r;
}

/* Per half-edge: on its line, twin consistent, convex counter-clockwise turn; per vertex the sum
 * of face angles (2 pi inside, pi on the box, pi/2 at corners). */
static psimp_result psimp__partition_check_geometry(const psimp_partition *p, double tol, psimp_diag *diag)
{
    psimp_result r = PSIMP_OK;
    double *angle = NULL, *slack = NULL, *err = NULL;
    unsigned char *on_box = NULL, *multi = NULL;
    size_t i, f;
    const double two_pi = 6.28318530717958647692;
    angle = PSIMP__CAST(double *, psimp__calloc_array(p->alloc_ctx, p->vertex_count, sizeof(double)));
    slack = PSIMP__CAST(double *, psimp__calloc_array(p->alloc_ctx, p->vertex_count, sizeof(double)));
    err = PSIMP__CAST(double *, psimp__calloc_array(p->alloc_ctx, p->vertex_count, sizeof(double)));
    on_box = PSIMP__CAST(unsigned char *, psimp__calloc_array(p->alloc_ctx, p->vertex_count, 1));
    multi = PSIMP__CAST(unsigned char *, psimp__calloc_array(p->alloc_ctx, p->vertex_count, 1));
    if (p->vertex_count && (!angle || !slack || !err || !on_box || !multi)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < p->vertex_count; ++i) err[i] = psimp__partition_vertex_error(p, (psimp_index)i);
    /* vertices with an edge on a line other than the two that define them */
    for (f = 0; f < p->face_count; ++f)
        for (i = 0; i < p->faces[f].count; ++i) {
            const psimp_partition_halfedge *e = &p->halfedges[p->faces[f].first + i];
            const psimp_partition_vertex *o = &p->vertices[e->origin];
            if (e->line != o->line0 && e->line != o->line1) multi[e->origin] = 1;
        }
    for (f = 0; f < p->face_count; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        psimp_index k;
        double area = psimp__partition_face_area_normalized(p, (psimp_index)f);
        if (!(area > 0.0)) PSIMP__CHECK_FAIL("face %lu is not counter-clockwise (area %.3g)", (unsigned long)f, area);
        for (k = 0; k < fc->count; ++k) {
            psimp_index h = fc->first + k, hn = fc->first + (k + 1) % fc->count;
            psimp_index hp = fc->first + (k + fc->count - 1) % fc->count;
            const psimp_partition_halfedge *e = &p->halfedges[h];
            const psimp_partition_vertex *o = &p->vertices[e->origin];
            const psimp_partition_vertex *d = &p->vertices[p->halfedges[hn].origin];
            const psimp_partition_vertex *q = &p->vertices[p->halfedges[hp].origin];
            psimp_line2 L = p->lines[e->line].line;
            double ox = d->x - o->x, oy = d->y - o->y, ix = q->x - o->x, iy = q->y - o->y, cr, dt, len, a, tol_a;
            psimp_vec2 po, pd;
            po.x = o->x; po.y = o->y; pd.x = d->x; pd.y = d->y;
            len = sqrt(ox * ox + oy * oy);
            if (e->origin == p->halfedges[hn].origin || !(len > 0.0))
                PSIMP__CHECK_FAIL("half-edge %lu (face %lu) has zero length", (unsigned long)h, (unsigned long)f);
            if (!(fabs(psimp_line2_distance(L, po)) <= tol) || !(fabs(psimp_line2_distance(L, pd)) <= tol))
                PSIMP__CHECK_FAIL("half-edge %lu is not on its line %lu", (unsigned long)h, (unsigned long)e->line);
            if (e->twin == PSIMP_NONE) {
                if (!p->lines[e->line].is_boundary)
                    PSIMP__CHECK_FAIL("half-edge %lu has no twin but is not on the box", (unsigned long)h);
                on_box[e->origin] = 1;
                on_box[p->halfedges[hn].origin] = 1;
            } else {
                const psimp_partition_halfedge *t = &p->halfedges[e->twin];
                if (t->twin != h || t->line != e->line || t->origin != p->halfedges[hn].origin ||
                    p->halfedges[psimp__partition_next(p, e->twin)].origin != e->origin)
                    PSIMP__CHECK_FAIL("half-edge %lu and its twin %lu disagree", (unsigned long)h,
                                      (unsigned long)e->twin);
            }
            /* interior angle at o, from the outgoing edge counter-clockwise to the incoming one */
            cr = ox * iy - oy * ix;
            dt = ox * ix + oy * iy;
            a = atan2(cr, dt);
            if (a < 0.0) a += two_pi;
            /* coordinates carry rounding error (psimp__partition_vertex_error): on an edge of length
             * l that is error / l of angle. Was 1e-15 / l for every vertex: an intersection of
             * lines 0.2 degrees apart carries ~1e-14, and a flat corner next to an edge of 4e-6
             * then bent beyond it by rounding alone (the simplification's rounds were undone
             * there again and again, and a 500-building city came out unsimplified) */
            tol_a = 1e-9 + (err[e->origin] + err[p->halfedges[hn].origin]) / len +
                    (err[e->origin] + err[p->halfedges[hp].origin]) / sqrt(ix * ix + iy * iy);
            if (multi[e->origin] || multi[p->halfedges[hn].origin] || multi[p->halfedges[hp].origin])
                tol_a += 2.0 * tol / len + 2.0 * tol / sqrt(ix * ix + iy * iy);
            slack[e->origin] += tol_a;
            if (!(a <= 3.14159265358979323846 + tol_a) || !(a > 0.0))
                PSIMP__CHECK_FAIL("face %lu is not convex at vertex %lu (angle %.17g)", (unsigned long)f,
                                  (unsigned long)e->origin, a);
            angle[e->origin] += a;
        }
    }
    for (i = 0; i < p->vertex_count; ++i) {
        double want = on_box[i] ? 3.14159265358979323846 : two_pi;
        if (on_box[i] && p->lines[p->vertices[i].line0].is_boundary && p->lines[p->vertices[i].line1].is_boundary)
            want = 0.5 * 3.14159265358979323846;
        if (!(fabs(angle[i] - want) <= 1e-6 + slack[i]))
            PSIMP__CHECK_FAIL("faces around vertex %lu cover %.17g rad, not %.17g: faces overlap or leave a gap",
                              (unsigned long)i, angle[i], want);
    }
done:
    psimp__free(p->alloc_ctx, angle, p->vertex_count * sizeof(double));
    psimp__free(p->alloc_ctx, slack, p->vertex_count * sizeof(double));
    psimp__free(p->alloc_ctx, err, p->vertex_count * sizeof(double));
    psimp__free(p->alloc_ctx, on_box, p->vertex_count);
    psimp__free(p->alloc_ctx, multi, p->vertex_count);
    return r;
}

/* Combinatorial invariants: the tiling of the box, Euler, lines sharing vertices, edges
 * sharing vertex pairs. */
static psimp_result psimp__partition_check_combinatorics(const psimp_partition *p, psimp_diag *diag)
{
    psimp_result r = PSIMP_OK;
    uint64_t *inc = NULL, *pairs = NULL, *ends = NULL;
    size_t n_inc = 0, n_pairs = 0, cap_pairs = 0, i, e, j;
    double sum = 0.0, box_area, bw, bh;
    long euler;
    for (i = 0; i < p->face_count; ++i) sum += psimp__partition_face_area_normalized(p, (psimp_index)i);
    bw = (p->box[2] - p->box[0]) / p->frame.scale;
    bh = (p->box[3] - p->box[1]) / p->frame.scale;
    box_area = bw * bh;
    if (!(fabs(sum - box_area) <= 1e-9 * box_area))
        PSIMP__CHECK_FAIL("faces cover %.17g of a box of area %.17g", sum, box_area);
    e = psimp_partition_edge_count(p);
    euler = (long)p->vertex_count - (long)e + (long)p->face_count;
    if (euler != 1)
        PSIMP__CHECK_FAIL("Euler: V - E + F = %lu - %lu + %lu = %ld, not 1", (unsigned long)p->vertex_count,
                          (unsigned long)e, (unsigned long)p->face_count, euler);
    if ((r = psimp__partition_incidences(p, &inc, &n_inc)) != PSIMP_OK) goto done;
    /* every vertex is used, and its defining lines are among its lines */
    for (i = 0, j = 0; i < p->vertex_count; ++i) {
        int has0 = 0, has1 = 0;
        for (; j < n_inc && (inc[j] >> 32) == i; ++j) {
            psimp_index l = (psimp_index)(inc[j] & 0xFFFFFFFFu);
            has0 |= l == p->vertices[i].line0;
            has1 |= l == p->vertices[i].line1;
        }
        if (!has0 || !has1)
            PSIMP__CHECK_FAIL("vertex %lu: no edge on one of its defining lines (or isolated)", (unsigned long)i);
    }
    if ((r = psimp__partition_line_pairs(p, inc, n_inc, &pairs, &n_pairs, &cap_pairs)) != PSIMP_OK) goto done;
    for (i = 1; i < n_pairs; ++i)
        if (pairs[i] == pairs[i - 1])
            PSIMP__CHECK_FAIL("lines %lu and %lu share more than one vertex", (unsigned long)(pairs[i] >> 32),
                              (unsigned long)(pairs[i] & 0xFFFFFFFFu));
    ends = PSIMP__CAST(uint64_t *, psimp__alloc_array(p->alloc_ctx, p->halfedge_count, sizeof(uint64_t)));
    if (p->halfedge_count && !ends) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < p->halfedge_count; ++i)
        ends[i] = ((uint64_t)p->halfedges[i].origin << 32) |
                  p->halfedges[psimp__partition_next(p, (psimp_index)i)].origin;
    if ((r = psimp__sort_u64(p->alloc_ctx, ends, p->halfedge_count, sizeof(uint64_t))) != PSIMP_OK)
        goto done;
    for (i = 1; i < p->halfedge_count; ++i)
        if (ends[i] == ends[i - 1])
            PSIMP__CHECK_FAIL("vertices %lu and %lu share more than one edge", (unsigned long)(ends[i] >> 32),
                              (unsigned long)(ends[i] & 0xFFFFFFFFu));
done:
    psimp__free(p->alloc_ctx, ends, p->halfedge_count * sizeof(uint64_t));
    psimp__free(p->alloc_ctx, pairs, cap_pairs * sizeof(uint64_t));
    psimp__free(p->alloc_ctx, inc, p->halfedge_count * 2 * sizeof(uint64_t));
    return r;
}
#undef PSIMP__CHECK_FAIL

PSIMP_API psimp_result psimp_partition_check(const psimp_partition *p, double tolerance, psimp_diag *diag)
{
    psimp_result r;
    if (diag) memset(diag, 0, sizeof(*diag));
    if (!p || tolerance < 0.0) return PSIMP_ERR_INVALID_ARGUMENT;
    if (tolerance == 0.0) tolerance = 1e-7;
    if (p->face_count == 0 && p->halfedge_count == 0 && p->vertex_count == 0) {
        psimp__diag_set(diag, 0, 0, "the partition is empty: it has no faces");
        return PSIMP_ERR_INTERNAL;
    }
    if ((r = psimp__partition_check_indices(p, tolerance, diag)) != PSIMP_OK) return r;
    if ((r = psimp__partition_check_geometry(p, tolerance, diag)) != PSIMP_OK) return r;
    return psimp__partition_check_combinatorics(p, diag);
}

/* =========================================================================
 * >>kinetic   Kinetic partition of 2D segments (paper section 5)         [impl]
 * =========================================================================
 * 1. Box = bbox + margin; coordinates snapped to 2^-40 in a power-of-two frame. 2. Lines: by
 *    decreasing length each segment joins the lowest line within 2^-38 of both endpoints; nearly
 *    parallel lines take one exact class direction; members unite into disjoint pieces with two
 *    growing ends each. 3. A point on a line is a "cut" by another line (or by the perpendicular
 *    through an endpoint), ordered exactly. Ends walk a uniform grid lazily (not at all when every
 *    line is parallel); registrations pair them with what is in the cell; one heap in (time, end,
 *    line) order. An end at X = L x M stops iff M covers X then; every "covers" answer commits
 *    the covering end never to stop before X, so float ties cannot leave a dangling edge.
 * 4. Arrangement from the final extents (exact sorts along lines and around vertices), vertices
 *    numbered by their two lowest lines (grid and all-pairs agree bit for bit). 5. Vertices closer
 *    than 2^-36 (near-concurrency) are contracted cluster by cluster where that stays valid, the
 *    rest at finer thresholds down to 2^-52. Paper-silent choices: time ties go to the lower end
 *    index (at an L-junction one end passes); K counts per end. */

#define PSIMP__KIN_TOL (1.0 / 274877906944.0) /* 2^-38: collinearity tolerance, normalized */
#define PSIMP__KIN_CODE_STEP 0u
#define PSIMP__KIN_CODE_JOIN 0xFFFFFFFFu

typedef struct psimp__kin_cut { double cx, cy, mx, my; } psimp__kin_cut;
typedef struct psimp__kin_line {
    double px, py, dx, dy;     /* exact grid point and exact direction */
    double ux, uy, len;        /* float unit direction and |d| */
    psimp_index piece_first, piece_count;
} psimp__kin_line;
typedef struct psimp__kin_piece {
    psimp_index line;
    psimp__kin_cut lo, hi;     /* original extent, lo before hi along d */
    double speed_lo, speed_hi;
} psimp__kin_piece;
typedef struct psimp__kin_end {
    psimp_index line, start, stop, commit, exit_line, neighbour;
    int dir, alive, crossings;
    double s0, speed, s_exit, s_join;
    uint32_t step, pushed;     /* pushed: 1 exit event, 2 join event (scheduled one step ahead) */
    uint32_t cells[4];         /* cells of its previous stretch (+ 1, 0 = none): already registered */
} psimp__kin_end;
typedef struct psimp__kin_entry { psimp_index line, tag, next; } psimp__kin_entry;
typedef struct psimp__kin_event { double t; uint32_t end, code; } psimp__kin_event;
typedef struct psimp__kin_rec { psimp_index a, b; } psimp__kin_rec;

typedef struct psimp__kin {
    void *ac;
    size_t nseg, nlines, npieces, nends;
    psimp__kin_line *lines;
    psimp__kin_piece *pieces;
    psimp__kin_end *ends;
    double bx0, by0, bx1, by1;  /* snapped box, snapping frame */
    double scx, scy, ssc;       /* snapping frame: world = (scx, scy) + ssc * u, ssc a power of 2 */
    double ox, oy, osc;         /* snapping frame -> output frame: out = (o + osc * u) */
    /* grid */
    double gx0, gy0, cs, step;
    size_t gw, gh;
    psimp_index *cell_head;
    psimp_index *cell_dir;      /* line of the first entry; PSIMP_NONE once the cell holds two
                                   directions (until then nothing in it can meet anything) */
    psimp__kin_entry *entries;
    size_t nentries, centries;
    psimp_index *line_stamp;
    uint32_t stamp;
    /* heap and records */
    psimp__kin_event *heap;
    size_t nheap, cheap;
    psimp__kin_rec *recs;
    size_t nrecs, crecs;
    uint64_t *pairs;           /* hash set of the (end, line) events pushed, key + 1 (0 = empty) */
    size_t npairs, cpairs;
    int K;
    double thr;                /* third rule, normalized time; 0 = off */
    psimp_result err;
    size_t stopped;
} psimp__kin;

/* ---- cuts and positions along a line ---------------------------------------------------- */

/* A reference r < nlines is the cut of a line by line r; nlines + 2 p + (0 lo, 1 hi) the cut
 * by the perpendicular through an endpoint of piece p. */
static psimp__kin_cut psimp__kin_cut_of(const psimp__kin *k, psimp_index r)
{
    psimp__kin_cut c;
    if (r < k->nlines) {
        const psimp__kin_line *l = &k->lines[r];
        c.cx = l->px; c.cy = l->py; c.mx = l->dx; c.my = l->dy;
        return c;
    }
    r -= (psimp_index)k->nlines;
    return (r & 1u) ? k->pieces[r >> 1].hi : k->pieces[r >> 1].lo;
}
static int psimp__kin_order(const psimp__kin *k, psimp_index line, psimp_index a, psimp_index b)
{
    const psimp__kin_line *l = &k->lines[line];
    psimp__kin_cut ca, cb;
    psimp_vec2 p, d, c1, m1, c2, m2;
    if (a == b) return 0;
    ca = psimp__kin_cut_of(k, a);
    cb = psimp__kin_cut_of(k, b);
    p.x = l->px; p.y = l->py; d.x = l->dx; d.y = l->dy;
    c1.x = ca.cx; c1.y = ca.cy; m1.x = ca.mx; m1.y = ca.my;
    c2.x = cb.cx; c2.y = cb.cy; m2.x = cb.mx; m2.y = cb.my;
    return psimp_exact_line_order(p, d, c1, m1, c2, m2);
}
/* Float coordinate along the line (normalized units from its point P). */
static double psimp__kin_s(const psimp__kin *k, psimp_index line, psimp_index r)
{
    const psimp__kin_line *l = &k->lines[line];
    psimp__kin_cut c = psimp__kin_cut_of(k, r);
    double num = (c.cx - l->px) * c.my - (c.cy - l->py) * c.mx;
    double den = l->dx * c.my - l->dy * c.mx;
    return num / den * l->len;
}
static int psimp__kin_parallel(const psimp__kin *k, psimp_index a, psimp_index b)
{
    psimp_vec2 u, v;
    u.x = k->lines[a].dx; u.y = k->lines[a].dy;
    v.x = k->lines[b].dx; v.y = k->lines[b].dy;
    return psimp_exact_cross_sign(u, v) == 0;
}
/* The time at which end e reaches the cut r of its line: the one deterministic function. */
static double psimp__kin_time(const psimp__kin *k, psimp_index e, psimp_index r)
{
    const psimp__kin_end *en = &k->ends[e];
    double ds = fabs(psimp__kin_s(k, en->line, r) - en->s0);
    if (ds < 1e-9 && psimp__kin_order(k, en->line, r, en->start) == 0) return 0.0;
    return ds / en->speed;
}
/* Sign of (a - b) in the direction of end e. */
static int psimp__kin_ahead(const psimp__kin *k, psimp_index e, psimp_index a, psimp_index b)
{
    return k->ends[e].dir * psimp__kin_order(k, k->ends[e].line, a, b);
}

/* ---- heap and records ------------------------------------------------------------------- */

static int psimp__kin_less(const psimp__kin_event *a, const psimp__kin_event *b)
{
    if (a->t != b->t) return a->t < b->t;
    if (a->end != b->end) return a->end < b->end;
    return a->code < b->code;
}
static void psimp__kin_push(psimp__kin *k, double t, psimp_index end, uint32_t code)
{
    psimp__kin_event ev;
    size_t i;
    if (k->err != PSIMP_OK) return;
    if (PSIMP__GROW(k->ac, k->heap, k->cheap, k->nheap + 1) != PSIMP_OK) { k->err = PSIMP_ERR_OUT_OF_MEMORY; return; }
    ev.t = t; ev.end = end; ev.code = code;
    i = k->nheap++;
    while (i > 0 && psimp__kin_less(&ev, &k->heap[(i - 1) / 4])) { /* 4-ary: half the depth */
        k->heap[i] = k->heap[(i - 1) / 4];
        i = (i - 1) / 4;
    }
    k->heap[i] = ev;
}
static psimp__kin_event psimp__kin_pop(psimp__kin *k)
{
    psimp__kin_event top = k->heap[0], last = k->heap[--k->nheap];
    size_t i = 0, n = k->nheap, c, j, m;
    while ((c = 4 * i + 1) < n) {
        m = c;
        for (j = c + 1; j < c + 4 && j < n; ++j)
            if (psimp__kin_less(&k->heap[j], &k->heap[m])) m = j;
        if (!psimp__kin_less(&k->heap[m], &last)) break;
        k->heap[i] = k->heap[m];
        i = m;
    }
    if (n > 0) k->heap[i] = last;
    return top;
}
/* Inserts (end, line) in the set of scheduled crossings; returns 1 when it was not there. An
 * (end, line) pair is scheduled at most once, so every crossing is processed exactly once. */
static int psimp__kin_pair_new(psimp__kin *k, psimp_index e, psimp_index m)
{
    uint64_t key = (((uint64_t)e << 32) | (uint64_t)m) + 1u;
    size_t h, i;
    if (k->err != PSIMP_OK) return 0;
    if (2 * (k->npairs + 1) > k->cpairs) { /* rehash at half load */
        size_t nc = k->cpairs ? 2 * k->cpairs : 1024, j;
        uint64_t *nk = PSIMP__CAST(uint64_t *, psimp__calloc_array(k->ac, nc, sizeof(uint64_t)));
        if (!nk) { k->err = PSIMP_ERR_OUT_OF_MEMORY; return 0; }
        for (j = 0; j < k->cpairs; ++j)
            if (k->pairs[j]) {
                h = (size_t)((k->pairs[j] * 0x9E3779B97F4A7C15ull) >> 17) & (nc - 1);
                while (nk[h]) h = (h + 1) & (nc - 1);
                nk[h] = k->pairs[j];
            }
        psimp__free(k->ac, k->pairs, k->cpairs * sizeof(uint64_t));
        k->pairs = nk; k->cpairs = nc;
    }
    h = (size_t)((key * 0x9E3779B97F4A7C15ull) >> 17) & (k->cpairs - 1);
    for (i = 0; i < k->cpairs; ++i, h = (h + 1) & (k->cpairs - 1)) {
        if (k->pairs[h] == key) return 0;
        if (!k->pairs[h]) { k->pairs[h] = key; k->npairs++; return 1; }
    }
    return 0;
}
static void psimp__kin_record(psimp__kin *k, psimp_index a, psimp_index b)
{
    if (k->err != PSIMP_OK) return;
    if (k->nrecs >= 0x7FFFFFF0u) { k->err = PSIMP_ERR_TOO_LARGE; return; }
    if (PSIMP__GROW(k->ac, k->recs, k->crecs, k->nrecs + 1) != PSIMP_OK) { k->err = PSIMP_ERR_OUT_OF_MEMORY; return; }
    k->recs[k->nrecs].a = a < b ? a : b;
    k->recs[k->nrecs].b = a < b ? b : a;
    k->nrecs++;
}

/* ---- coverage ---------------------------------------------------------------------------- */

/* Has end b passed the cut r of its line before the key (t, e), and not stopped before it?
 * A yes is a commitment: b may not stop before r afterwards. */
static int psimp__kin_passed(psimp__kin *k, psimp_index b, psimp_index r, double t, psimp_index e)
{
    psimp__kin_end *en = &k->ends[b];
    double tb = psimp__kin_time(k, b, r);
    if (!(tb < t || (tb == t && b < e))) return 0;
    if (!en->alive) return psimp__kin_ahead(k, b, en->stop, r) >= 0;
    if (en->commit == PSIMP_NONE || psimp__kin_ahead(k, b, r, en->commit) > 0) en->commit = r;
    return 1;
}
/* Does line m cover its cut by line l at the key (t, e)? */
static int psimp__kin_covers(psimp__kin *k, psimp_index m, psimp_index l, double t, psimp_index e)
{
    const psimp__kin_line *ln = &k->lines[m];
    psimp_index lo = 0, hi, base, pc, pf;
    int olo, ohi;
    if (m < 4) return 1; /* box sides */
    pf = ln->piece_first; pc = ln->piece_count;
    if (pc == 0) return 0;
    base = (psimp_index)k->nlines;
    hi = pc;
    while (lo < hi) { /* first piece whose hi end is not before the cut */
        psimp_index mid = lo + (hi - lo) / 2;
        if (psimp__kin_order(k, m, base + 2 * (pf + mid) + 1, l) < 0) lo = mid + 1; else hi = mid;
    }
    if (lo < pc) {
        psimp_index p = pf + lo;
        olo = psimp__kin_order(k, m, l, base + 2 * p);
        ohi = psimp__kin_order(k, m, l, base + 2 * p + 1);
        if (olo > 0 && ohi < 0) return 1;
        if (ohi == 0) return psimp__kin_passed(k, 2 * p + 1, l, t, e);
        if (psimp__kin_passed(k, 2 * p, l, t, e)) return 1;
        if (olo == 0 || lo == 0) return 0;
        return psimp__kin_passed(k, 2 * (p - 1) + 1, l, t, e);
    }
    return psimp__kin_passed(k, 2 * (pf + pc - 1) + 1, l, t, e);
}

/* ---- grid registration ------------------------------------------------------------------- */

/* Pushes the event of end e at its cut by line m, if e is alive and the cut lies ahead. */
static void psimp__kin_try_push(psimp__kin *k, psimp_index e, psimp_index m)
{
    const psimp__kin_end *en = &k->ends[e];
    const psimp__kin_line *a, *b;
    double s;
    if (!en->alive || m == en->line || psimp__kin_parallel(k, en->line, m)) return;
    if (psimp__kin_ahead(k, e, m, en->start) < 0) return;
    a = &k->lines[en->line]; b = &k->lines[m];
    if (fabs(a->ux * b->uy - a->uy * b->ux) > 1e-4) { /* well conditioned: drop cuts beyond the box */
        s = psimp__kin_s(k, en->line, m);
        if (en->dir * (s - en->s_exit) > 1e-7) return;
    }
    if (psimp__kin_pair_new(k, e, m)) psimp__kin_push(k, psimp__kin_time(k, e, m), e, (uint32_t)m + 1u);
}
/* Original pieces that cross or touch: record or schedule the time-zero events. */
static void psimp__kin_pair_pieces(psimp__kin *k, psimp_index pa, psimp_index pb)
{
    psimp_index la = k->pieces[pa].line, lb = k->pieces[pb].line, base = (psimp_index)k->nlines;
    int a0, a1, b0, b1;
    if (psimp__kin_parallel(k, la, lb)) return;
    a0 = psimp__kin_order(k, la, lb, base + 2 * pa); a1 = psimp__kin_order(k, la, lb, base + 2 * pa + 1);
    if (a0 < 0 || a1 > 0) return;
    b0 = psimp__kin_order(k, lb, la, base + 2 * pb); b1 = psimp__kin_order(k, lb, la, base + 2 * pb + 1);
    if (b0 < 0 || b1 > 0) return;
    if (a0 > 0 && a1 < 0 && b0 > 0 && b1 < 0) { psimp__kin_record(k, la, lb); return; }
    if (a0 == 0 && psimp__kin_pair_new(k, 2 * pa, lb)) psimp__kin_push(k, 0.0, 2 * pa, (uint32_t)lb + 1u);
    if (a1 == 0 && psimp__kin_pair_new(k, 2 * pa + 1, lb)) psimp__kin_push(k, 0.0, 2 * pa + 1, (uint32_t)lb + 1u);
    if (b0 == 0 && psimp__kin_pair_new(k, 2 * pb, la)) psimp__kin_push(k, 0.0, 2 * pb, (uint32_t)la + 1u);
    if (b1 == 0 && psimp__kin_pair_new(k, 2 * pb + 1, la)) psimp__kin_push(k, 0.0, 2 * pb + 1, (uint32_t)la + 1u);
}
/* Does the intersection of lines a and b (float estimate) lie in cell c, up to a margin? Pairs
 * are only scheduled from the cell of their intersection: both lines register that cell when both
 * reach the point. Ill-conditioned pairs (nearly parallel) are never filtered. */
static int psimp__kin_in_cell(const psimp__kin *k, size_t c, psimp_index a, psimp_index b)
{
    const psimp__kin_line *la = &k->lines[a], *lb = &k->lines[b];
    double den = la->ux * lb->uy - la->uy * lb->ux, t, x, y, x0, y0, m = 1e-9;
    size_t i = c % k->gw, j = c / k->gw;
    if (fabs(den) < 1e-4) return 1;
    t = ((lb->px - la->px) * lb->uy - (lb->py - la->py) * lb->ux) / den;
    x = la->px + t * la->ux; y = la->py + t * la->uy;
    x0 = k->gx0 + (double)i * k->cs; y0 = k->gy0 + (double)j * k->cs;
    if ((i > 0 && x < x0 - m) || (i + 1 < k->gw && x > x0 + k->cs + m)) return 0;
    if ((j > 0 && y < y0 - m) || (j + 1 < k->gh && y > y0 + k->cs + m)) return 0;
    return 1;
}
/* Registers (line, tag) in cell c and pairs it with everything already there. Tags below
 * 2 npieces are ends, above them original pieces. */
static void psimp__kin_register(psimp__kin *k, size_t c, psimp_index line, psimp_index tag)
{
    psimp_index q, h = k->cell_head[c], nend = (psimp_index)k->nends;
    if (h != PSIMP_NONE && k->entries[h].line == line && k->entries[h].tag == tag) return;
    if (h == PSIMP_NONE) k->cell_dir[c] = line;
    else if (k->cell_dir[c] != PSIMP_NONE && !psimp__kin_parallel(k, k->cell_dir[c], line)) k->cell_dir[c] = PSIMP_NONE;
    /* a cell of parallel lines only (all parallel input, long parallel rays) needs no pairing */
    for (q = k->cell_dir[c] == PSIMP_NONE ? h : PSIMP_NONE; q != PSIMP_NONE; q = k->entries[q].next) {
        psimp_index m = k->entries[q].line, t = k->entries[q].tag;
        if (m == line || !psimp__kin_in_cell(k, c, line, m)) continue;
        if (tag >= nend && t >= nend) { psimp__kin_pair_pieces(k, tag - nend, t - nend); continue; }
        if (tag < nend && k->line_stamp[m] != k->stamp) {
            k->line_stamp[m] = k->stamp;
            psimp__kin_try_push(k, tag, m);
        }
        if (t < nend) psimp__kin_try_push(k, t, line);
    }
    if (k->err != PSIMP_OK) return;
    if (k->nentries >= 0xFFFFFFF0u) { k->err = PSIMP_ERR_TOO_LARGE; return; }
    if (PSIMP__GROW(k->ac, k->entries, k->centries, k->nentries + 1) != PSIMP_OK) { k->err = PSIMP_ERR_OUT_OF_MEMORY; return; }
    k->entries[k->nentries].line = line;
    k->entries[k->nentries].tag = tag;
    k->entries[k->nentries].next = h;
    k->cell_head[c] = (psimp_index)k->nentries++;
}
/* Registers the stretch [s_a, s_b] of a line (float coordinates) in every cell its slightly
 * inflated bounding box touches. */
static void psimp__kin_register_stretch(psimp__kin *k, psimp_index line, double sa, double sb, psimp_index tag)
{
    const psimp__kin_line *l = &k->lines[line];
    double xa = l->px + l->ux * sa, ya = l->py + l->uy * sa, xb = l->px + l->ux * sb, yb = l->py + l->uy * sb;
    double eps = 1e-9, x0, x1, y0, y1;
    long i0, i1, j0, j1, i, j;
    x0 = (xa < xb ? xa : xb) - eps; x1 = (xa < xb ? xb : xa) + eps;
    y0 = (ya < yb ? ya : yb) - eps; y1 = (ya < yb ? yb : ya) + eps;
    i0 = (long)floor((x0 - k->gx0) / k->cs); i1 = (long)floor((x1 - k->gx0) / k->cs);
    j0 = (long)floor((y0 - k->gy0) / k->cs); j1 = (long)floor((y1 - k->gy0) / k->cs);
    if (i0 < 0) i0 = 0;
    if (j0 < 0) j0 = 0;
    if (i1 >= (long)k->gw) i1 = (long)k->gw - 1;
    if (j1 >= (long)k->gh) j1 = (long)k->gh - 1;
    if (++k->stamp == 0) { /* wrapped after 2^32 stretches: forget the old stamps */
        memset(k->line_stamp, 0, k->nlines * sizeof(psimp_index));
        k->stamp = 1;
    }
    if (tag < (psimp_index)k->nends) { /* a growing end: skip the cells of its previous stretch */
        uint32_t *prev = k->ends[tag].cells, now[4] = {0, 0, 0, 0};
        int nn = 0;
        for (j = j0; j <= j1; ++j)
            for (i = i0; i <= i1; ++i) {
                uint32_t c = (uint32_t)((size_t)j * k->gw + (size_t)i) + 1u;
                if (c != prev[0] && c != prev[1] && c != prev[2] && c != prev[3])
                    psimp__kin_register(k, (size_t)c - 1u, line, tag);
                if (nn < 4) now[nn++] = c;
            }
        memcpy(prev, now, sizeof(now));
        return;
    }
    for (j = j0; j <= j1; ++j)
        for (i = i0; i <= i1; ++i) psimp__kin_register(k, (size_t)j * k->gw + (size_t)i, line, tag);
}

/* ---- events ------------------------------------------------------------------------------ */

static void psimp__kin_stop(psimp__kin *k, psimp_index e, psimp_index at)
{
    k->ends[e].alive = 0;
    k->ends[e].stop = at;
    k->stopped++;
}
/* One step of end e: registers the next stretch of its ray, schedules the following step. */
static void psimp__kin_step(psimp__kin *k, psimp_index e)
{
    psimp__kin_end *en = &k->ends[e];
    double sa = en->s0 + en->dir * (double)en->step * k->step, sb = sa + en->dir * k->step;
    double ahead = sb + en->dir * k->step;
    int last = en->dir * (sb - en->s_exit) >= 0.0;
    /* the box and the next piece get their events one step before the walk gets there, which
     * keeps the heap small */
    if (!(en->pushed & 1u) && en->dir * (ahead - en->s_exit) >= 0.0) {
        en->pushed |= 1u;
        psimp__kin_push(k, psimp__kin_time(k, e, en->exit_line), e, en->exit_line + 1u);
    }
    if (en->neighbour != PSIMP_NONE && !(en->pushed & 2u) && en->dir * (ahead - en->s_join) >= 0.0) {
        en->pushed |= 2u;
        psimp__kin_push(k, psimp__kin_time(k, e, k->ends[en->neighbour].start), e, PSIMP__KIN_CODE_JOIN);
    }
    if (last) sb = en->s_exit;
    psimp__kin_register_stretch(k, en->line, sa, sb, e);
    en->step++;
    if (!last) psimp__kin_push(k, (double)en->step * k->step / en->speed, e, PSIMP__KIN_CODE_STEP);
}
/* Paper's third rule: is the next intersection beyond the cut x within the threshold? */
static int psimp__kin_next_close(psimp__kin *k, psimp_index e, psimp_index x, double t)
{
    psimp__kin_end *en = &k->ends[e];
    const psimp__kin_line *l = &k->lines[en->line];
    double sx = psimp__kin_s(k, en->line, x), reach = k->thr * en->speed, sy;
    double xa, ya, xb, yb, eps = 1e-9;
    long i0, i1, j0, j1, i, j;
    psimp_index q;
    if (en->dir * (en->s_exit - sx) < reach) return 1;
    xa = l->px + l->ux * sx; ya = l->py + l->uy * sx;
    xb = xa + en->dir * l->ux * reach; yb = ya + en->dir * l->uy * reach;
    i0 = (long)floor(((xa < xb ? xa : xb) - eps - k->gx0) / k->cs);
    i1 = (long)floor(((xa < xb ? xb : xa) + eps - k->gx0) / k->cs);
    j0 = (long)floor(((ya < yb ? ya : yb) - eps - k->gy0) / k->cs);
    j1 = (long)floor(((ya < yb ? yb : ya) + eps - k->gy0) / k->cs);
    if (i0 < 0) i0 = 0;
    if (j0 < 0) j0 = 0;
    if (i1 >= (long)k->gw) i1 = (long)k->gw - 1;
    if (j1 >= (long)k->gh) j1 = (long)k->gh - 1;
    for (j = j0; j <= j1; ++j)
        for (i = i0; i <= i1; ++i)
            for (q = k->cell_head[(size_t)j * k->gw + (size_t)i]; q != PSIMP_NONE; q = k->entries[q].next) {
                psimp_index m = k->entries[q].line;
                if (m == en->line || m == x || psimp__kin_parallel(k, en->line, m)) continue;
                if (psimp__kin_ahead(k, e, m, x) <= 0) continue;
                sy = psimp__kin_s(k, en->line, m);
                if (en->dir * (sy - sx) >= reach) continue;
                if (psimp__kin_covers(k, m, en->line, t, e)) return 1;
            }
    return 0;
}
/* End e reaches its cut by line m at time t. */
static void psimp__kin_event_cross(psimp__kin *k, psimp_index e, psimp_index m, double t)
{
    psimp__kin_end *en = &k->ends[e];
    psimp_index l = en->line;
    if (!en->alive) { /* only record: an event that float time ordered after the stop */
        if (psimp__kin_ahead(k, e, en->stop, m) >= 0 && psimp__kin_covers(k, m, l, t, e)) psimp__kin_record(k, l, m);
        return;
    }
    if (en->neighbour != PSIMP_NONE && psimp__kin_passed(k, en->neighbour, m, t, e)) {
        psimp__kin_stop(k, e, m); /* joined the next piece of its own line */
        return;
    }
    if (m < 4) { psimp__kin_record(k, l, m); psimp__kin_stop(k, e, m); return; }
    if (!psimp__kin_covers(k, m, l, t, e)) return;
    psimp__kin_record(k, l, m);
    if (en->commit != PSIMP_NONE && psimp__kin_ahead(k, e, m, en->commit) < 0) return;
    if (en->crossings > 0) { en->crossings--; return; }
    if (k->thr > 0.0 && psimp__kin_next_close(k, e, m, t)) return;
    psimp__kin_stop(k, e, m);
}

static psimp_result psimp__kin_run(psimp__kin *k, const psimp_kinetic_options *o)
{
    psimp__kin_event ev, last;
    size_t count = 0;
    psimp_index e;
    last.t = -1.0; last.end = PSIMP_NONE; last.code = 0;
    while (k->nheap > 0 && k->err == PSIMP_OK) {
        ev = psimp__kin_pop(k);
        if (ev.t == last.t && ev.end == last.end && ev.code == last.code) continue; /* duplicate */
        last = ev;
        e = ev.end;
        if ((++count & 4095u) == 0 && o->progress &&
            o->progress(o->progress_user, "kinetic", 0.9 * (double)k->stopped / (double)(k->nends ? k->nends : 1)))
            return PSIMP_ERR_CANCELLED;
        if (ev.code == PSIMP__KIN_CODE_STEP) {
            if (k->ends[e].alive) psimp__kin_step(k, e);
        } else if (ev.code == PSIMP__KIN_CODE_JOIN) {
            if (k->ends[e].alive) psimp__kin_stop(k, e, k->ends[k->ends[e].neighbour].start);
        } else {
            psimp__kin_event_cross(k, e, (psimp_index)(ev.code - 1u), ev.t);
        }
    }
    return k->err;
}

/* ---- set-up: frame, lines, pieces, ends, grid ------------------------------------------- */

typedef struct psimp__kin_hslot { int32_t ti, ci; psimp_index head; } psimp__kin_hslot;
typedef struct psimp__kin_group {
    size_t cap;                 /* hash slots (power of two) */
    psimp__kin_hslot *slots;
    psimp_index *next;          /* chain of provisional lines */
    double *geo;                /* per provisional line: px py ux uy theta c */
    psimp_index *rep;           /* representative segment, PSIMP_NONE for the box sides */
    size_t count;
} psimp__kin_group;

#define PSIMP__KIN_HASH_STEP 1e-7

static size_t psimp__kin_hash(int32_t ti, int32_t ci, size_t cap)
{
    uint64_t key = ((uint64_t)(uint32_t)ti << 32) | (uint64_t)(uint32_t)ci;
    return (size_t)((key * 0x9E3779B97F4A7C15ull) >> 20) & (cap - 1);
}
static psimp__kin_hslot *psimp__kin_slot(psimp__kin_group *g, int32_t ti, int32_t ci)
{
    size_t h = psimp__kin_hash(ti, ci, g->cap), n;
    for (n = 0; n < g->cap; ++n, h = (h + 1) & (g->cap - 1)) {
        psimp__kin_hslot *s = &g->slots[h];
        if (s->head == PSIMP_NONE || (s->ti == ti && s->ci == ci)) return s;
    }
    return NULL; /* never: the table is at most a quarter full */
}
/* Canonical angle in [0, pi) and offset of the line through p with direction u (unit). */
static void psimp__kin_theta_c(double px, double py, double ux, double uy, double *theta, double *c)
{
    if (uy < 0.0 || (uy == 0.0 && ux < 0.0)) { ux = -ux; uy = -uy; }
    *theta = atan2(uy, ux);
    if (*theta >= 3.141592653589793) *theta = 0.0;
    *c = -uy * px + ux * py;
}
static void psimp__kin_group_add(psimp__kin_group *g, double px, double py, double ux, double uy, psimp_index rep)
{
    double *q = g->geo + 6 * g->count;
    psimp__kin_hslot *s;
    q[0] = px; q[1] = py; q[2] = ux; q[3] = uy;
    psimp__kin_theta_c(px, py, ux, uy, &q[4], &q[5]);
    g->rep[g->count] = rep;
    s = psimp__kin_slot(g, (int32_t)floor(q[4] / PSIMP__KIN_HASH_STEP), (int32_t)floor(q[5] / PSIMP__KIN_HASH_STEP));
    if (s->head == PSIMP_NONE) {
        s->ti = (int32_t)floor(q[4] / PSIMP__KIN_HASH_STEP);
        s->ci = (int32_t)floor(q[5] / PSIMP__KIN_HASH_STEP);
    }
    g->next[g->count] = s->head;
    s->head = (psimp_index)g->count;
    g->count++;
}
/* Lowest provisional line within the tolerance of both endpoints of segment q (x0 y0 x1 y1). */
static psimp_index psimp__kin_group_find(psimp__kin_group *g, const double *q)
{
    double dx = q[2] - q[0], dy = q[3] - q[1], len = sqrt(dx * dx + dy * dy), th, c, w, wc, th2, c2;
    psimp_index best = PSIMP_NONE, l;
    int pass;
    int32_t ti, ci;
    psimp__kin_theta_c(q[0], q[1], dx / len, dy / len, &th, &c);
    w = 2.0 * PSIMP__KIN_TOL / len + 1e-15;
    if (w > 1e-6) w = 1e-6;
    wc = PSIMP__KIN_TOL + 2.0 * w + 1e-15;
    for (pass = 0; pass < 3; ++pass) {
        th2 = th; c2 = c;
        if (pass == 1) { if (th - w >= 0.0) continue; th2 = th + 3.141592653589793; c2 = -c; }
        if (pass == 2) { if (th + w < 3.141592653589793) continue; th2 = th - 3.141592653589793; c2 = -c; }
        for (ti = (int32_t)floor((th2 - w) / PSIMP__KIN_HASH_STEP); ti <= (int32_t)floor((th2 + w) / PSIMP__KIN_HASH_STEP); ++ti)
            for (ci = (int32_t)floor((c2 - wc) / PSIMP__KIN_HASH_STEP); ci <= (int32_t)floor((c2 + wc) / PSIMP__KIN_HASH_STEP); ++ci) {
                psimp__kin_hslot *s = psimp__kin_slot(g, ti, ci);
                if (!s || s->head == PSIMP_NONE) continue;
                for (l = s->head; l != PSIMP_NONE; l = g->next[l]) {
                    const double *p = g->geo + 6 * l;
                    double d0 = -p[3] * (q[0] - p[0]) + p[2] * (q[1] - p[1]);
                    double d1 = -p[3] * (q[2] - p[0]) + p[2] * (q[3] - p[1]);
                    if (fabs(d0) <= PSIMP__KIN_TOL && fabs(d1) <= PSIMP__KIN_TOL && l < best) best = l;
                }
            }
    }
    return best;
}

typedef struct psimp__kin_iv { psimp__kin_cut lo, hi; double slo, shi; } psimp__kin_iv;
typedef struct psimp__kin_lensort { double len; psimp_index seg; } psimp__kin_lensort;
typedef struct psimp__kin_ivctx { const psimp__kin_line *line; } psimp__kin_ivctx;

static int psimp__kin_cmp_len(const void *a, const void *b, void *ctx)
{
    const psimp__kin_lensort *x = PSIMP__CAST(const psimp__kin_lensort *, a), *y = PSIMP__CAST(const psimp__kin_lensort *, b);
    (void)ctx;
    if (x->len != y->len) return x->len > y->len ? -1 : 1;
    return x->seg < y->seg ? -1 : (x->seg > y->seg);
}
static int psimp__kin_cut_cmp(const psimp__kin_line *l, const psimp__kin_cut *a, const psimp__kin_cut *b)
{
    psimp_vec2 p, d, c1, m1, c2, m2;
    p.x = l->px; p.y = l->py; d.x = l->dx; d.y = l->dy;
    c1.x = a->cx; c1.y = a->cy; m1.x = a->mx; m1.y = a->my;
    c2.x = b->cx; c2.y = b->cy; m2.x = b->mx; m2.y = b->my;
    return psimp_exact_line_order(p, d, c1, m1, c2, m2);
}
static int psimp__kin_cmp_iv(const void *a, const void *b, void *ctx)
{
    const psimp__kin_ivctx *c = PSIMP__CAST(const psimp__kin_ivctx *, ctx);
    const psimp__kin_iv *x = PSIMP__CAST(const psimp__kin_iv *, a), *y = PSIMP__CAST(const psimp__kin_iv *, b);
    return psimp__kin_cut_cmp(c->line, &x->lo, &y->lo);
}

/* Scratch of the set-up, freed in one place. */
typedef struct psimp__kin_work {
    double *sn;                 /* 4 per segment: snapped normalized endpoints */
    psimp_index *seg_line;      /* final line of each segment, PSIMP_NONE when skipped */
    psimp_index *member_first, *members; /* segments of each line, ascending */
    psimp__kin_group g;
    psimp__kin_lensort *order;
    psimp_index *prov_final;
    psimp__kin_iv *iv;
} psimp__kin_work;

static void psimp__kin_work_free(void *ac, psimp__kin_work *w, size_t n)
{
    psimp__free(ac, w->sn, 4 * n * sizeof(double));
    psimp__free(ac, w->seg_line, n * sizeof(psimp_index));
    psimp__free(ac, w->member_first, (n + 5) * sizeof(psimp_index));
    psimp__free(ac, w->members, n * sizeof(psimp_index));
    psimp__free(ac, w->g.slots, w->g.cap * sizeof(psimp__kin_hslot));
    psimp__free(ac, w->g.next, (n + 4) * sizeof(psimp_index));
    psimp__free(ac, w->g.geo, 6 * (n + 4) * sizeof(double));
    psimp__free(ac, w->g.rep, (n + 4) * sizeof(psimp_index));
    psimp__free(ac, w->order, n * sizeof(psimp__kin_lensort));
    psimp__free(ac, w->prov_final, (n + 4) * sizeof(psimp_index));
    psimp__free(ac, w->iv, n * sizeof(psimp__kin_iv));
    memset(w, 0, sizeof(*w));
}

/* Groups the snapped segments into lines: box sides first (0..3), then by lowest member. */
static psimp_result psimp__kin_group_lines(psimp__kin *k, psimp__kin_work *w, size_t n, size_t *skipped)
{
    psimp__kin_group *g = &w->g;
    size_t i, nv = 0, cap = 64, nl;
    const double bx[4] = {k->bx0, k->bx1, k->bx1, k->bx0}, by[4] = {k->by0, k->by0, k->by1, k->by1};
    const double ux[4] = {1, 0, -1, 0}, uy[4] = {0, 1, 0, -1};
    psimp_result r;
    while (cap < 4 * (n + 4)) cap *= 2;
    g->cap = cap;
    g->slots = PSIMP__CAST(psimp__kin_hslot *, psimp__alloc_array(k->ac, cap, sizeof(psimp__kin_hslot)));
    g->next = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, n + 4, sizeof(psimp_index)));
    g->geo = PSIMP__CAST(double *, psimp__alloc_array(k->ac, 6 * (n + 4), sizeof(double)));
    g->rep = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, n + 4, sizeof(psimp_index)));
    w->prov_final = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, n + 4, sizeof(psimp_index)));
    w->order = PSIMP__CAST(psimp__kin_lensort *, psimp__alloc_array(k->ac, n, sizeof(psimp__kin_lensort)));
    if (!g->slots || !g->next || !g->geo || !g->rep || !w->prov_final || (n && !w->order))
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < cap; ++i) g->slots[i].head = PSIMP_NONE;
    for (i = 0; i < 4; ++i) psimp__kin_group_add(g, bx[i], by[i], ux[i], uy[i], PSIMP_NONE);
    for (i = 0; i < n; ++i) {
        const double *q = w->sn + 4 * i;
        w->seg_line[i] = PSIMP_NONE;
        if (q[0] == q[2] && q[1] == q[3]) { ++*skipped; continue; }
        w->order[nv].len = (q[2] - q[0]) * (q[2] - q[0]) + (q[3] - q[1]) * (q[3] - q[1]);
        w->order[nv].seg = (psimp_index)i;
        nv++;
    }
    r = psimp__sort(k->ac, w->order, nv, sizeof(psimp__kin_lensort), psimp__kin_cmp_len, NULL);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < nv; ++i) {
        psimp_index s = w->order[i].seg, l;
        const double *q = w->sn + 4 * s;
        l = psimp__kin_group_find(g, q);
        if (l == PSIMP_NONE) {
            double dx = q[2] - q[0], dy = q[3] - q[1], len = sqrt(dx * dx + dy * dy);
            l = (psimp_index)g->count;
            psimp__kin_group_add(g, q[0], q[1], dx / len, dy / len, s);
        }
        w->seg_line[s] = l; /* provisional for now */
    }
    /* final numbering: box sides, then provisional lines by their lowest member */
    for (i = 0; i < g->count; ++i) w->prov_final[i] = i < 4 ? (psimp_index)i : PSIMP_NONE;
    nl = 4;
    for (i = 0; i < n; ++i) {
        psimp_index l = w->seg_line[i];
        if (l == PSIMP_NONE) continue;
        if (w->prov_final[l] == PSIMP_NONE) w->prov_final[l] = (psimp_index)nl++;
        w->seg_line[i] = w->prov_final[l];
    }
    k->nlines = nl;
    k->lines = PSIMP__CAST(psimp__kin_line *, psimp__calloc_array(k->ac, nl, sizeof(psimp__kin_line)));
    if (!k->lines) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < g->count; ++i) {
        psimp__kin_line *L = &k->lines[w->prov_final[i]];
        if (i < 4) {
            L->px = bx[i]; L->py = by[i];
            L->dx = bx[(i + 1) & 3] - bx[i]; L->dy = by[(i + 1) & 3] - by[i];
        } else {
            const double *q = w->sn + 4 * g->rep[i];
            L->px = q[0]; L->py = q[1]; L->dx = q[2] - q[0]; L->dy = q[3] - q[1];
        }
    }
    return PSIMP_OK;
}

/* Member lists, line orientation (along the first member), float directions. */
static psimp_result psimp__kin_members(psimp__kin *k, psimp__kin_work *w, size_t n)
{
    size_t i, nl = k->nlines;
    psimp_index *fill;
    w->member_first = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, n + 5, sizeof(psimp_index)));
    w->members = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, n, sizeof(psimp_index)));
    if (!w->member_first || (n && !w->members)) return PSIMP_ERR_OUT_OF_MEMORY;
    /* member_first has n + 5 >= nl + 1 slots; counts first, then prefix sums */
    for (i = 0; i < n; ++i)
        if (w->seg_line[i] != PSIMP_NONE) w->member_first[w->seg_line[i] + 1]++;
    for (i = 0; i < nl; ++i) w->member_first[i + 1] += w->member_first[i];
    fill = w->prov_final; /* reuse as cursor (n + 4 >= nl slots) */
    for (i = 0; i < nl; ++i) fill[i] = w->member_first[i];
    for (i = 0; i < n; ++i)
        if (w->seg_line[i] != PSIMP_NONE) w->members[fill[w->seg_line[i]]++] = (psimp_index)i;
    for (i = 0; i < nl; ++i) {
        psimp__kin_line *L = &k->lines[i];
        if (i >= 4) {
            const double *q = w->sn + 4 * w->members[w->member_first[i]];
            if (L->dx * (q[2] - q[0]) + L->dy * (q[3] - q[1]) < 0.0) { L->dx = -L->dx; L->dy = -L->dy; }
        }
        L->len = sqrt(L->dx * L->dx + L->dy * L->dy);
        L->ux = L->dx / L->len; L->uy = L->dy / L->len;
    }
    return PSIMP_OK;
}

/* Direction classes: a line whose direction is within d_L = 2^-38 / (extent of its members from
 * its point) of a class takes the class direction exactly (its members move by at most 2^-38), so
 * nearly parallel input (parallel in the world, not after snapping) is exactly parallel: rays of
 * one class never pair, cells of one class are skipped, all-parallel input needs no walk.
 * Classes are founded by the longest lines first (box sides first of all); float decisions,
 * deterministic, only a choice of representation: every later decision is exact on the result. */
typedef struct psimp__kin_cslot { int32_t ti; psimp_index head; } psimp__kin_cslot;
static int psimp__kin_class_find(const psimp__kin *k, const psimp__kin_cslot *sl, size_t cap, const psimp_index *next,
                                 psimp_index i, double dl)
{
    const psimp__kin_line *L = &k->lines[i];
    double th, c, w = dl + 1e-15;
    int pass;
    int32_t ti;
    psimp_index best = PSIMP_NONE;
    psimp__kin_theta_c(0.0, 0.0, L->ux, L->uy, &th, &c);
    for (pass = 0; pass < 3; ++pass) {
        double t2 = th;
        if (pass == 1) { if (th - w >= 0.0) continue; t2 = th + 3.141592653589793; }
        if (pass == 2) { if (th + w < 3.141592653589793) continue; t2 = th - 3.141592653589793; }
        for (ti = (int32_t)floor((t2 - w) / PSIMP__KIN_HASH_STEP); ti <= (int32_t)floor((t2 + w) / PSIMP__KIN_HASH_STEP); ++ti) {
            size_t h = psimp__kin_hash(ti, 0, cap), n;
            for (n = 0; n < cap && sl[h].head != PSIMP_NONE && sl[h].ti != ti; ++n) h = (h + 1) & (cap - 1);
            if (sl[h].head != PSIMP_NONE && sl[h].ti == ti) {
                psimp_index r;
                for (r = sl[h].head; r != PSIMP_NONE; r = next[r]) {
                    const psimp__kin_line *R = &k->lines[r];
                    if (fabs(L->ux * R->uy - L->uy * R->ux) <= dl && r < best) best = r;
                }
            }
        }
    }
    return (int)(best == PSIMP_NONE ? -1 : (long)best);
}
static void psimp__kin_class_add(const psimp__kin *k, psimp__kin_cslot *sl, size_t cap, psimp_index *next, psimp_index i)
{
    double th, c;
    size_t h;
    int32_t ti;
    psimp__kin_theta_c(0.0, 0.0, k->lines[i].ux, k->lines[i].uy, &th, &c);
    ti = (int32_t)floor(th / PSIMP__KIN_HASH_STEP);
    h = psimp__kin_hash(ti, 0, cap);
    while (sl[h].head != PSIMP_NONE && sl[h].ti != ti) h = (h + 1) & (cap - 1);
    sl[h].ti = ti;
    next[i] = sl[h].head;
    sl[h].head = i;
}
static psimp_result psimp__kin_classes(psimp__kin *k, const psimp__kin_work *w)
{
    size_t nl = k->nlines, cap = 64, i, j;
    psimp__kin_lensort *ord = PSIMP__CAST(psimp__kin_lensort *, psimp__alloc_array(k->ac, nl, sizeof(psimp__kin_lensort)));
    psimp__kin_cslot *sl;
    psimp_index *next = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nl, sizeof(psimp_index)));
    psimp_result r = PSIMP_OK;
    while (cap < 4 * nl) cap *= 2;
    sl = PSIMP__CAST(psimp__kin_cslot *, psimp__alloc_array(k->ac, cap, sizeof(psimp__kin_cslot)));
    if (!ord || !next || !sl) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < cap; ++i) sl[i].head = PSIMP_NONE;
    for (i = 0; i < nl; ++i) { /* extent of the members from the line's point */
        const psimp__kin_line *L = &k->lines[i];
        double ext = i < 4 ? 1e300 : 0.0;
        for (j = i < 4 ? 0 : w->member_first[i]; i >= 4 && j < w->member_first[i + 1]; ++j) {
            const double *q = w->sn + 4 * w->members[j];
            double a = fabs((q[0] - L->px) * L->ux + (q[1] - L->py) * L->uy), b = fabs((q[2] - L->px) * L->ux + (q[3] - L->py) * L->uy);
            ext = a > ext ? a : ext; ext = b > ext ? b : ext;
        }
        ord[i].len = ext; ord[i].seg = (psimp_index)i;
    }
    if ((r = psimp__sort(k->ac, ord, nl, sizeof(psimp__kin_lensort), psimp__kin_cmp_len, NULL)) != PSIMP_OK) goto done;
    for (i = 0; i < nl; ++i) {
        psimp_index l = ord[i].seg;
        psimp__kin_line *L = &k->lines[l];
        double dl = l < 4 ? 0.0 : PSIMP__KIN_TOL / (ord[i].len > 1e-300 ? ord[i].len : 1e-300);
        int c;
        if (dl > 1e-6) dl = 1e-6;
        c = l < 4 ? -1 : psimp__kin_class_find(k, sl, cap, next, l, dl);
        if (c < 0) { if (l < 2 || l >= 4) psimp__kin_class_add(k, sl, cap, next, l); continue; }
        {
            const psimp__kin_line *R = &k->lines[c];
            double sg = L->dx * R->dx + L->dy * R->dy < 0.0 ? -1.0 : 1.0;
            L->dx = sg * R->dx; L->dy = sg * R->dy;
            L->len = R->len; L->ux = sg * R->ux; L->uy = sg * R->uy;
        }
    }
done:
    psimp__free(k->ac, ord, nl * sizeof(psimp__kin_lensort));
    psimp__free(k->ac, next, nl * sizeof(psimp_index));
    psimp__free(k->ac, sl, cap * sizeof(psimp__kin_cslot));
    return r;
}

/* Unites the members of every line into disjoint pieces and creates their two ends. */
static psimp_result psimp__kin_pieces(psimp__kin *k, psimp__kin_work *w, size_t n, const double *speeds)
{
    size_t i, j, np = 0;
    psimp__kin_ivctx ctx;
    psimp_result r;
    w->iv = PSIMP__CAST(psimp__kin_iv *, psimp__alloc_array(k->ac, n, sizeof(psimp__kin_iv)));
    k->pieces = PSIMP__CAST(psimp__kin_piece *, psimp__alloc_array(k->ac, n, sizeof(psimp__kin_piece)));
    if (n && (!w->iv || !k->pieces)) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 4; i < k->nlines; ++i) {
        psimp__kin_line *L = &k->lines[i];
        size_t m = 0, b = w->member_first[i], e = w->member_first[i + 1];
        for (j = b; j < e; ++j) {
            psimp_index s = w->members[j];
            const double *q = w->sn + 4 * s;
            psimp__kin_iv *v = &w->iv[m];
            double sp = speeds ? speeds[s] : 1.0;
            int o;
            v->lo.cx = q[0]; v->lo.cy = q[1]; v->hi.cx = q[2]; v->hi.cy = q[3];
            v->lo.mx = v->hi.mx = -L->dy; v->lo.my = v->hi.my = L->dx;
            v->slo = v->shi = sp;
            o = psimp__kin_cut_cmp(L, &v->lo, &v->hi);
            if (o == 0) continue; /* shorter than the tolerance across the line: a point */
            if (o > 0) { psimp__kin_cut t = v->lo; v->lo = v->hi; v->hi = t; }
            m++;
        }
        ctx.line = L;
        r = psimp__sort(k->ac, w->iv, m, sizeof(psimp__kin_iv), psimp__kin_cmp_iv, &ctx);
        if (r != PSIMP_OK) return r;
        L->piece_first = (psimp_index)np;
        for (j = 0; j < m; ++j) {
            psimp__kin_iv *v = &w->iv[j];
            psimp__kin_piece *p = &k->pieces[np - (np > L->piece_first ? 1 : 0)];
            if (np > L->piece_first && psimp__kin_cut_cmp(L, &v->lo, &p->hi) <= 0) {
                if (psimp__kin_cut_cmp(L, &v->hi, &p->hi) > 0) { p->hi = v->hi; p->speed_hi = v->shi; }
                continue;
            }
            p = &k->pieces[np++];
            p->line = (psimp_index)i; p->lo = v->lo; p->hi = v->hi; p->speed_lo = v->slo; p->speed_hi = v->shi;
        }
        L->piece_count = (psimp_index)np - L->piece_first;
    }
    k->npieces = np;
    k->nends = 2 * np;
    k->ends = PSIMP__CAST(psimp__kin_end *, psimp__calloc_array(k->ac, k->nends, sizeof(psimp__kin_end)));
    if (k->nends && !k->ends) return PSIMP_ERR_OUT_OF_MEMORY;
    return PSIMP_OK;
}

/* Exit side of the ray of end e: the nearest box side it leaves through. */
static psimp_index psimp__kin_exit(const psimp__kin *k, psimp_index e)
{
    const psimp__kin_end *en = &k->ends[e];
    const psimp__kin_line *L = &k->lines[en->line];
    double vx = en->dir * L->dx, vy = en->dir * L->dy;
    int out[4];
    psimp_index j, best = PSIMP_NONE;
    out[0] = vy < 0.0; out[1] = vx > 0.0; out[2] = vy > 0.0; out[3] = vx < 0.0;
    for (j = 0; j < 4; ++j) {
        if (!out[j]) continue;
        if (best == PSIMP_NONE || psimp__kin_ahead(k, e, j, best) < 0) best = j;
    }
    return best;
}
static void psimp__kin_init_ends(psimp__kin *k)
{
    size_t p;
    psimp_index base = (psimp_index)k->nlines;
    for (p = 0; p < k->npieces; ++p) {
        const psimp__kin_piece *pc = &k->pieces[p];
        const psimp__kin_line *L = &k->lines[pc->line];
        int side;
        for (side = 0; side < 2; ++side) {
            psimp_index e = (psimp_index)(2 * p + (size_t)side);
            psimp__kin_end *en = &k->ends[e];
            en->line = pc->line;
            en->dir = side ? 1 : -1;
            en->start = base + e;
            en->stop = en->commit = PSIMP_NONE;
            en->alive = 1;
            en->crossings = k->K;
            en->speed = side ? pc->speed_hi : pc->speed_lo;
            en->s0 = psimp__kin_s(k, pc->line, en->start);
            en->neighbour = PSIMP_NONE;
            if (!side && p > L->piece_first) en->neighbour = e - 1;
            if (side && p + 1 < (size_t)L->piece_first + L->piece_count) en->neighbour = e + 1;
        }
    }
    for (p = 0; p < k->nends; ++p) {
        psimp__kin_end *en = &k->ends[p];
        en->exit_line = psimp__kin_exit(k, (psimp_index)p);
        en->s_exit = psimp__kin_s(k, en->line, en->exit_line);
    }
}

/* All the lines parallel (one direction class): nothing can meet anything but the box and the
 * next piece of its own line, so no end walks the grid (that walk would cost O(n^1.5)); each end
 * gets its exit and join events at once, in the same (time, end, code) order as a walk. */
static psimp_result psimp__kin_start_parallel(psimp__kin *k)
{
    size_t e;
    for (e = 0; e < k->nends; ++e) {
        psimp__kin_end *en = &k->ends[e];
        en->pushed = 3u;
        psimp__kin_push(k, psimp__kin_time(k, (psimp_index)e, en->exit_line), (psimp_index)e, en->exit_line + 1u);
        if (en->neighbour != PSIMP_NONE)
            psimp__kin_push(k, psimp__kin_time(k, (psimp_index)e, k->ends[en->neighbour].start), (psimp_index)e,
                            PSIMP__KIN_CODE_JOIN);
    }
    return k->err;
}
/* Grid, original pieces in their cells, first events. */
static psimp_result psimp__kin_start(psimp__kin *k, size_t grid_max)
{
    double w = k->bx1 - k->bx0, h = k->by1 - k->by0, big = w > h ? w : h, sa, sb;
    size_t G = 1, cells, p, e;
    int one_dir;
    while (G * G < k->npieces && G < grid_max) G++;
    k->cs = big / (double)G;
    k->gw = (size_t)ceil(w / k->cs); k->gh = (size_t)ceil(h / k->cs);
    if (k->gw < 1) k->gw = 1;
    if (k->gh < 1) k->gh = 1;
    if (k->gw > G) k->gw = G;
    if (k->gh > G) k->gh = G;
    k->gx0 = k->bx0; k->gy0 = k->by0;
    k->step = 0.5 * k->cs;
    cells = k->gw * k->gh;
    k->cell_head = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, cells, sizeof(psimp_index)));
    k->cell_dir = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, cells, sizeof(psimp_index)));
    k->line_stamp = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, k->nlines, sizeof(psimp_index)));
    if (!k->cell_head || !k->cell_dir || !k->line_stamp) return PSIMP_ERR_OUT_OF_MEMORY;
    for (p = 0; p < cells; ++p) k->cell_head[p] = PSIMP_NONE;
    /* typical sizes up front: fewer regrowth copies (everything still grows on demand) */
    if (PSIMP__GROW(k->ac, k->heap, k->cheap, 4 * k->nends + 16) != PSIMP_OK ||
        PSIMP__GROW(k->ac, k->entries, k->centries, 4 * k->nends + 16) != PSIMP_OK)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (p = 5, one_dir = 1; p < k->nlines && one_dir; ++p) one_dir = psimp__kin_parallel(k, 4, (psimp_index)p);
    if (one_dir) return psimp__kin_start_parallel(k);
    for (p = 0; p < k->npieces && k->err == PSIMP_OK; ++p) {
        psimp_index l = k->pieces[p].line, base = (psimp_index)k->nlines;
        double s0 = psimp__kin_s(k, l, base + 2 * (psimp_index)p), s1 = psimp__kin_s(k, l, base + 2 * (psimp_index)p + 1);
        size_t i, steps = (size_t)ceil((s1 - s0) / k->step);
        if (steps < 1) steps = 1;
        for (i = 0; i < steps && k->err == PSIMP_OK; ++i) {
            sa = s0 + (double)i * k->step;
            sb = i + 1 == steps ? s1 : sa + k->step;
            psimp__kin_register_stretch(k, l, sa, sb, (psimp_index)(k->nends + p));
        }
    }
    for (e = 0; e < k->nends; ++e) {
        psimp__kin_end *en = &k->ends[e];
        psimp__kin_push(k, 0.0, (psimp_index)e, PSIMP__KIN_CODE_STEP);
        if (en->neighbour != PSIMP_NONE) en->s_join = psimp__kin_s(k, en->line, k->ends[en->neighbour].start);
    }
    return k->err;
}

/* ---- the arrangement from the final extents --------------------------------------------- */

typedef struct psimp__kin_inc { psimp_index rec, other; } psimp__kin_inc;
typedef struct psimp__kin_sortctx { const psimp__kin *k; psimp_index line; } psimp__kin_sortctx;
typedef struct psimp__kin_out { psimp_index he, vx; } psimp__kin_out;

static int psimp__kin_cmp_inc(const void *a, const void *b, void *ctx)
{
    const psimp__kin_sortctx *c = PSIMP__CAST(const psimp__kin_sortctx *, ctx);
    const psimp__kin_inc *x = PSIMP__CAST(const psimp__kin_inc *, a), *y = PSIMP__CAST(const psimp__kin_inc *, b);
    int o = psimp__kin_order(c->k, c->line, x->other, y->other);
    if (o) return o;
    if (x->other != y->other) return x->other < y->other ? -1 : 1;
    return x->rec < y->rec ? -1 : (x->rec > y->rec);
}
static int psimp__kin_cmp_out(const void *a, const void *b, void *ctx)
{
    const psimp__kin_sortctx *c = PSIMP__CAST(const psimp__kin_sortctx *, ctx);
    const psimp__kin_out *x = PSIMP__CAST(const psimp__kin_out *, a), *y = PSIMP__CAST(const psimp__kin_out *, b);
    /* vx holds line * 2 + (1 when against the line's direction) */
    const psimp__kin_line *lx = &c->k->lines[x->vx >> 1], *ly = &c->k->lines[y->vx >> 1];
    psimp_vec2 u, v;
    u.x = (x->vx & 1u) ? -lx->dx : lx->dx; u.y = (x->vx & 1u) ? -lx->dy : lx->dy;
    v.x = (y->vx & 1u) ? -ly->dx : ly->dx; v.y = (y->vx & 1u) ? -ly->dy : ly->dy;
    return psimp_exact_angle_compare(u, v);
}
static psimp_index psimp__kin_find(psimp_index *parent, psimp_index x)
{
    psimp_index r = x, t;
    while (parent[r] != r) r = parent[r];
    while (parent[x] != r) { t = parent[x]; parent[x] = r; x = t; }
    return r;
}

typedef struct psimp__kin_bw {
    size_t n_inc, n_rec, n_lines, n_lv, n_piece, n_v, n_he;
    psimp_index *inc_off, *parent, *rec_v, *lv_off, *lv, *lv_ref, *ivlo, *ivhi, *inside;
    psimp__kin_inc *inc, *inc_tmp;
    psimp_index *he_origin, *he_code, *out_off, *pos, *next, *face, *vmap, *hmap;
    psimp__kin_out *outs, *outs_tmp;
} psimp__kin_bw;

static void psimp__kin_bw_free(void *ac, psimp__kin_bw *b)
{
    size_t I = sizeof(psimp_index);
    psimp__free(ac, b->inc_off, (b->n_lines + 1) * I);
    psimp__free(ac, b->parent, b->n_rec * I);
    psimp__free(ac, b->rec_v, b->n_rec * I);
    psimp__free(ac, b->lv_off, (b->n_lines + 1) * I);
    psimp__free(ac, b->lv, b->n_inc * I);
    psimp__free(ac, b->lv_ref, b->n_inc * I);
    psimp__free(ac, b->inside, b->n_inc * I);
    psimp__free(ac, b->ivlo, b->n_piece * I);
    psimp__free(ac, b->ivhi, b->n_piece * I);
    psimp__free(ac, b->inc, b->n_inc * sizeof(psimp__kin_inc));
    psimp__free(ac, b->inc_tmp, b->n_inc * sizeof(psimp__kin_inc));
    psimp__free(ac, b->he_origin, b->n_he * I);
    psimp__free(ac, b->he_code, b->n_he * I);
    psimp__free(ac, b->out_off, (b->n_v + 1) * I);
    psimp__free(ac, b->pos, b->n_he * I);
    psimp__free(ac, b->next, b->n_he * I);
    psimp__free(ac, b->face, b->n_he * I);
    psimp__free(ac, b->hmap, b->n_he * I);
    psimp__free(ac, b->vmap, b->n_v * I);
    psimp__free(ac, b->outs, b->n_he * sizeof(psimp__kin_out));
    psimp__free(ac, b->outs_tmp, b->n_he * sizeof(psimp__kin_out));
}

/* Vertices: records sorted along each line, equal positions united. */
static psimp_result psimp__kin_vertices(const psimp__kin *k, psimp__kin_bw *b)
{
    size_t i, j, nl = k->nlines, nr = k->nrecs, nv = 0;
    psimp__kin_sortctx ctx;
    psimp_index *fill;
    b->n_lines = nl; b->n_rec = nr; b->n_inc = 2 * nr;
    b->inc_off = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, nl + 1, sizeof(psimp_index)));
    b->lv_off = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, nl + 1, sizeof(psimp_index)));
    b->parent = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nr, sizeof(psimp_index)));
    b->rec_v = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nr, sizeof(psimp_index)));
    b->inc = PSIMP__CAST(psimp__kin_inc *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp__kin_inc)));
    b->inc_tmp = PSIMP__CAST(psimp__kin_inc *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp__kin_inc)));
    b->lv = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp_index)));
    b->lv_ref = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp_index)));
    b->inside = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp_index)));
    if (!b->inc_off || !b->lv_off || !b->parent || !b->rec_v || !b->inc || !b->inc_tmp || !b->lv || !b->lv_ref || !b->inside)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < nr; ++i) { b->inc_off[k->recs[i].a + 1]++; b->inc_off[k->recs[i].b + 1]++; b->parent[i] = (psimp_index)i; }
    for (i = 0; i < nl; ++i) b->inc_off[i + 1] += b->inc_off[i];
    fill = b->lv_off; /* cursor, reset below */
    for (i = 0; i < nl; ++i) fill[i] = b->inc_off[i];
    for (i = 0; i < nr; ++i) {
        psimp__kin_inc *x = &b->inc[fill[k->recs[i].a]++];
        psimp__kin_inc *y = &b->inc[fill[k->recs[i].b]++];
        x->rec = (psimp_index)i; x->other = k->recs[i].b;
        y->rec = (psimp_index)i; y->other = k->recs[i].a;
    }
    ctx.k = k;
    for (i = 0; i < nl; ++i) {
        size_t s = b->inc_off[i], e = b->inc_off[i + 1];
        ctx.line = (psimp_index)i;
        if (e - s > 1)
            psimp__msort_rec(PSIMP__CAST(unsigned char *, (void *)(b->inc + s)), PSIMP__CAST(unsigned char *, (void *)b->inc_tmp), e - s,
                             sizeof(psimp__kin_inc), psimp__kin_cmp_inc, &ctx);
        for (j = s + 1; j < e; ++j)
            if (psimp__kin_order(k, (psimp_index)i, b->inc[j - 1].other, b->inc[j].other) == 0) {
                psimp_index ra = psimp__kin_find(b->parent, b->inc[j - 1].rec), rb = psimp__kin_find(b->parent, b->inc[j].rec);
                if (ra != rb) b->parent[ra > rb ? ra : rb] = ra < rb ? ra : rb;
            }
    }
    for (i = 0; i < nr; ++i) {
        psimp_index r = psimp__kin_find(b->parent, (psimp_index)i);
        b->rec_v[i] = r == i ? (psimp_index)nv++ : b->rec_v[r];
    }
    b->n_v = nv;
    /* distinct vertices along each line */
    b->lv_off[0] = 0;
    for (i = 0, j = 0; i < nl; ++i) {
        size_t s = b->inc_off[i], e = b->inc_off[i + 1], t;
        for (t = s; t < e; ++t) {
            psimp_index v = b->rec_v[b->inc[t].rec];
            if (t > s && b->lv[j - 1] == v) continue;
            b->lv[j] = v; b->lv_ref[j] = b->inc[t].other; j++;
        }
        b->lv_off[i + 1] = (psimp_index)j;
    }
    b->n_lv = j;
    return PSIMP_OK;
}

/* Edges between consecutive vertices of a line inside its covered intervals; half-edge 2e runs
 * along the line, 2e + 1 against it. */
static psimp_result psimp__kin_edges(const psimp__kin *k, psimp__kin_bw *b)
{
    size_t i, t, ne = 0;
    b->n_piece = k->npieces;
    b->ivlo = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, k->npieces, sizeof(psimp_index)));
    b->ivhi = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, k->npieces, sizeof(psimp_index)));
    if (k->npieces && (!b->ivlo || !b->ivhi)) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < k->nlines; ++i) {
        const psimp__kin_line *L = &k->lines[i];
        size_t s = b->lv_off[i], e = b->lv_off[i + 1], ni = 0, j = 0, p;
        psimp_index li = (psimp_index)i;
        for (p = L->piece_first; p < (size_t)L->piece_first + L->piece_count; ++p) {
            psimp_index lo = k->ends[2 * p].stop, hi = k->ends[2 * p + 1].stop;
            if (ni > 0 && psimp__kin_order(k, li, lo, b->ivhi[ni - 1]) <= 0) {
                if (psimp__kin_order(k, li, hi, b->ivhi[ni - 1]) > 0) b->ivhi[ni - 1] = hi;
                continue;
            }
            b->ivlo[ni] = lo; b->ivhi[ni] = hi; ni++;
        }
        for (t = s; t < e; ++t) {
            if (i < 4) { b->inside[t] = 0; continue; }
            while (j < ni && psimp__kin_order(k, li, b->ivhi[j], b->lv_ref[t]) < 0) j++;
            b->inside[t] = (j < ni && psimp__kin_order(k, li, b->ivlo[j], b->lv_ref[t]) <= 0) ? (psimp_index)j : PSIMP_NONE;
        }
        for (t = s; t + 1 < e; ++t)
            if (b->inside[t] != PSIMP_NONE && b->inside[t] == b->inside[t + 1]) ne++;
    }
    b->n_he = 2 * ne;
    if (ne > 0x7FFFFFF0u) return PSIMP_ERR_TOO_LARGE;
    b->he_origin = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * ne, sizeof(psimp_index)));
    b->he_code = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * ne, sizeof(psimp_index)));
    if (ne && (!b->he_origin || !b->he_code)) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0, ne = 0; i < k->nlines; ++i)
        for (t = b->lv_off[i]; t + 1 < b->lv_off[i + 1]; ++t)
            if (b->inside[t] != PSIMP_NONE && b->inside[t] == b->inside[t + 1]) {
                b->he_origin[2 * ne] = b->lv[t]; b->he_code[2 * ne] = (psimp_index)(2 * i);
                b->he_origin[2 * ne + 1] = b->lv[t + 1]; b->he_code[2 * ne + 1] = (psimp_index)(2 * i + 1);
                ne++;
            }
    return PSIMP_OK;
}

/* Angular order at every vertex, next pointers, face cycles (face ids in order of their first
 * half-edge; the outer cycle, the one with a box half-edge against its side, is marked NONE). */
static psimp_result psimp__kin_faces(const psimp__kin *k, psimp__kin_bw *b, size_t *nfaces)
{
    size_t i, nh = b->n_he, nv = b->n_v, nf = 0;
    psimp__kin_sortctx ctx;
    b->out_off = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, nv + 1, sizeof(psimp_index)));
    b->vmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nv, sizeof(psimp_index)));
    b->outs = PSIMP__CAST(psimp__kin_out *, psimp__alloc_array(k->ac, nh, sizeof(psimp__kin_out)));
    b->outs_tmp = PSIMP__CAST(psimp__kin_out *, psimp__alloc_array(k->ac, nh, sizeof(psimp__kin_out)));
    b->pos = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nh, sizeof(psimp_index)));
    b->next = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nh, sizeof(psimp_index)));
    b->face = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nh, sizeof(psimp_index)));
    if (!b->out_off || (nv && !b->vmap) || (nh && (!b->outs || !b->outs_tmp || !b->pos || !b->next || !b->face)))
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < nh; ++i) b->out_off[b->he_origin[i] + 1]++;
    for (i = 0; i < nv; ++i) { b->out_off[i + 1] += b->out_off[i]; b->vmap[i] = b->out_off[i]; }
    for (i = 0; i < nh; ++i) {
        psimp__kin_out *o = &b->outs[b->vmap[b->he_origin[i]]++];
        o->he = (psimp_index)i; o->vx = b->he_code[i];
    }
    ctx.k = k; ctx.line = 0;
    for (i = 0; i < nv; ++i) {
        size_t s = b->out_off[i], e = b->out_off[i + 1], t;
        if (e - s > 1)
            psimp__msort_rec(PSIMP__CAST(unsigned char *, (void *)(b->outs + s)), PSIMP__CAST(unsigned char *, (void *)b->outs_tmp), e - s,
                             sizeof(psimp__kin_out), psimp__kin_cmp_out, &ctx);
        for (t = s; t < e; ++t) b->pos[b->outs[t].he] = (psimp_index)(t - s);
    }
    for (i = 0; i < nh; ++i) {
        psimp_index tw = (psimp_index)(i ^ 1u), v = b->he_origin[tw];
        size_t s = b->out_off[v], deg = b->out_off[v + 1] - s;
        b->next[i] = b->outs[s + (b->pos[tw] + deg - 1) % deg].he;
        b->face[i] = PSIMP_NONE;
    }
    for (i = 0; i < nh; ++i) {
        psimp_index h = (psimp_index)i;
        size_t steps = 0;
        int outer = 0;
        if (b->face[i] != PSIMP_NONE) continue;
        do {
            if ((b->he_code[h] >> 1) < 4 && (b->he_code[h] & 1u)) outer = 1;
            b->face[h] = (psimp_index)nf;
            h = b->next[h];
            if (++steps > nh) return PSIMP_ERR_INTERNAL;
        } while (h != (psimp_index)i);
        if (outer) { /* the outer cycle: marked PSIMP_NONE - 1, dropped from the output */
            h = (psimp_index)i;
            do { b->face[h] = PSIMP_NONE - 1u; h = b->next[h]; } while (h != (psimp_index)i);
        } else {
            nf++;
        }
    }
    *nfaces = nf;
    return PSIMP_OK;
}

/* a b - c d rounded from its exact expansion: the meet of two nearly parallel lines keeps full
 * precision (the plain formula loses eps / sin(angle), 1e-13 of R at 1e-3 rad). */
static double psimp__kin_cross_acc(double a, double b, double c, double d)
{
    double h[4], s = 0.0;
    int n = psimp__exact_cross2(a, b, c, d, h), i;
    for (i = 0; i < n; ++i) s += h[i];
    return s;
}
typedef struct psimp__kin_vkey { psimp_index l0, l1, v; } psimp__kin_vkey;
static int psimp__kin_cmp_vkey(const void *a, const void *b, void *ctx)
{
    const psimp__kin_vkey *x = PSIMP__CAST(const psimp__kin_vkey *, a), *y = PSIMP__CAST(const psimp__kin_vkey *, b);
    (void)ctx;
    if (x->l0 != y->l0) return x->l0 < y->l0 ? -1 : 1;
    return x->l1 < y->l1 ? -1 : (x->l1 > y->l1);
}
/* Canonical vertex numbering: by the two lowest lines through the vertex, so the output does not
 * depend on the order in which the simulation met the vertices (grid or all pairs alike). The
 * defining pair is the most transverse pair of all the lines through the vertex. */
static psimp_result psimp__kin_output_vertices(const psimp__kin *k, psimp__kin_bw *b, size_t nf, psimp_partition *out)
{
    size_t i, j, t, nh = b->n_he, nv = b->n_v, kv = 0;
    psimp_index *vl_off, *vl;
    psimp__kin_vkey *keys;
    psimp_result r = PSIMP_OK;
    vl_off = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, nv + 1, sizeof(psimp_index)));
    vl = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, b->n_lv, sizeof(psimp_index)));
    keys = PSIMP__CAST(psimp__kin_vkey *, psimp__alloc_array(k->ac, nv, sizeof(psimp__kin_vkey)));
    if (!vl_off || (b->n_lv && !vl) || (nv && !keys)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < b->n_lv; ++i) vl_off[b->lv[i] + 1]++;
    for (i = 0; i < nv; ++i) { vl_off[i + 1] += vl_off[i]; b->vmap[i] = vl_off[i]; }
    for (i = 0; i < k->nlines; ++i) /* lines in increasing order: each vertex list comes out sorted */
        for (t = b->lv_off[i]; t < b->lv_off[i + 1]; ++t) vl[b->vmap[b->lv[t]]++] = (psimp_index)i;
    for (i = 0; i < nv; ++i) b->vmap[i] = PSIMP_NONE;
    for (i = 0; i < nh; ++i)
        if (b->face[i] < nf) b->vmap[b->he_origin[i]] = 0;
    for (i = 0; i < nv; ++i)
        if (b->vmap[i] != PSIMP_NONE) {
            keys[kv].l0 = vl[vl_off[i]];
            keys[kv].l1 = vl_off[i + 1] - vl_off[i] > 1 ? vl[vl_off[i] + 1] : PSIMP_NONE;
            keys[kv].v = (psimp_index)i;
            kv++;
        }
    if ((r = psimp__sort(k->ac, keys, kv, sizeof(psimp__kin_vkey), psimp__kin_cmp_vkey, NULL)) != PSIMP_OK) goto done;
    out->vertices = PSIMP__CAST(psimp_partition_vertex *, psimp__calloc_array(k->ac, kv, sizeof(psimp_partition_vertex)));
    if (kv && !out->vertices) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    out->vertex_count = kv;
    for (j = 0; j < kv; ++j) {
        psimp_index v = keys[j].v, a0 = PSIMP_NONE, a1 = PSIMP_NONE;
        psimp_partition_vertex *pv = &out->vertices[j];
        const psimp__kin_line *la, *lb;
        double best = -1.0, tt;
        size_t p, q;
        b->vmap[v] = (psimp_index)j;
        for (p = vl_off[v]; p < vl_off[v + 1]; ++p)
            for (q = p + 1; q < vl_off[v + 1]; ++q) {
                const psimp__kin_line *x = &k->lines[vl[p]], *y = &k->lines[vl[q]];
                double sn = fabs(x->ux * y->uy - x->uy * y->ux);
                if (sn > best) { best = sn; a0 = vl[p]; a1 = vl[q]; }
            }
        if (a0 == PSIMP_NONE) { r = PSIMP_ERR_INTERNAL; goto done; }
        pv->line0 = a0; pv->line1 = a1;
        la = &k->lines[a0]; lb = &k->lines[a1];
        tt = psimp__kin_cross_acc(lb->px - la->px, lb->dy, lb->py - la->py, lb->dx) /
             psimp__kin_cross_acc(la->dx, lb->dy, la->dy, lb->dx);
        pv->x = k->ox + k->osc * (la->px + tt * la->dx);
        pv->y = k->oy + k->osc * (la->py + tt * la->dy);
    }
done:
    psimp__free(k->ac, vl_off, (nv + 1) * sizeof(psimp_index));
    psimp__free(k->ac, vl, b->n_lv * sizeof(psimp_index));
    psimp__free(k->ac, keys, nv * sizeof(psimp__kin_vkey));
    return r;
}

/* Half-edges and faces of the partition, face-major, each face from its lowest half-edge. */
static psimp_result psimp__kin_output_cells(const psimp__kin *k, psimp__kin_bw *b, size_t nf, psimp_partition *out)
{
    size_t i, nh = b->n_he, kh = 0, f;
    psimp_index *start;
    psimp_result r;
    b->hmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nh, sizeof(psimp_index)));
    if (nh && !b->hmap) return PSIMP_ERR_OUT_OF_MEMORY;
    if ((r = psimp__kin_output_vertices(k, b, nf, out)) != PSIMP_OK) return r;
    for (i = 0; i < nh; ++i) kh += b->face[i] < nf;
    out->halfedges = PSIMP__CAST(psimp_partition_halfedge *, psimp__calloc_array(k->ac, kh, sizeof(psimp_partition_halfedge)));
    out->faces = PSIMP__CAST(psimp_partition_face *, psimp__calloc_array(k->ac, nf, sizeof(psimp_partition_face)));
    start = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nf, sizeof(psimp_index)));
    if ((kh && !out->halfedges) || (nf && (!out->faces || !start))) {
        psimp__free(k->ac, start, nf * sizeof(psimp_index));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    out->halfedge_count = kh; out->face_count = nf;
    for (f = 0; f < nf; ++f) start[f] = PSIMP_NONE;
    for (i = 0; i < nh; ++i)
        if (b->face[i] < nf && start[b->face[i]] == PSIMP_NONE) start[b->face[i]] = (psimp_index)i;
    for (f = 0, kh = 0; f < nf; ++f) {
        psimp_index h = start[f];
        out->faces[f].first = (psimp_index)kh;
        do { b->hmap[h] = (psimp_index)kh++; h = b->next[h]; } while (h != start[f]);
        out->faces[f].count = (psimp_index)kh - out->faces[f].first;
    }
    for (i = 0; i < nh; ++i) {
        psimp_partition_halfedge *he;
        if (b->face[i] >= nf) continue;
        he = &out->halfedges[b->hmap[i]];
        he->origin = b->vmap[b->he_origin[i]];
        he->line = b->he_code[i] >> 1;
        he->face = b->face[i];
        he->twin = b->face[i ^ 1u] < nf ? b->hmap[i ^ 1u] : PSIMP_NONE;
    }
    psimp__free(k->ac, start, nf * sizeof(psimp_index));
    return PSIMP_OK;
}

/* Lines, segments and line_segments of the partition. */
static psimp_result psimp__kin_output_lines(const psimp__kin *k, const psimp__kin_work *w, const psimp_segment2 *segs,
                                            size_t n, psimp_partition *out)
{
    size_t i, j, nls = 0;
    const psimp_frame *fr = &out->frame;
    for (i = 4; i < k->nlines; ++i) nls += w->member_first[i + 1] - w->member_first[i];
    out->lines = PSIMP__CAST(psimp_partition_line *, psimp__calloc_array(k->ac, k->nlines, sizeof(psimp_partition_line)));
    out->segments = PSIMP__CAST(psimp_segment2 *, psimp__alloc_array(k->ac, n, sizeof(psimp_segment2)));
    out->line_segments = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nls, sizeof(psimp_index)));
    if (!out->lines || (n && !out->segments) || (nls && !out->line_segments)) return PSIMP_ERR_OUT_OF_MEMORY;
    out->line_count = k->nlines; out->segment_count = n; out->line_segment_count = nls;
    if (n) memcpy(out->segments, segs, n * sizeof(psimp_segment2));
    for (i = 0, nls = 0; i < k->nlines; ++i) {
        const psimp__kin_line *L = &k->lines[i];
        psimp_partition_line *pl = &out->lines[i];
        pl->line.a = -L->uy; pl->line.b = L->ux;
        pl->line.c = -(pl->line.a * (k->ox + k->osc * L->px) + pl->line.b * (k->oy + k->osc * L->py));
        pl->is_boundary = i < 4;
        pl->segment_first = (psimp_index)nls;
        if (i < 4) continue;
        for (j = w->member_first[i]; j < w->member_first[i + 1]; ++j) {
            const psimp_segment2 *s = &segs[w->members[j]];
            double x0 = (s->x0 - fr->cx) / fr->scale, y0 = (s->y0 - fr->cy) / fr->scale;
            double x1 = (s->x1 - fr->cx) / fr->scale, y1 = (s->y1 - fr->cy) / fr->scale;
            pl->fidelity[0] += 0.5 * (x0 * x0 + x1 * x1);
            pl->fidelity[1] += 0.5 * (x0 * y0 + x1 * y1);
            pl->fidelity[2] += 0.5 * (x0 + x1);
            pl->fidelity[3] += 0.5 * (y0 * y0 + y1 * y1);
            pl->fidelity[4] += 0.5 * (y0 + y1);
            pl->fidelity[5] += 1.0;
            out->line_segments[nls++] = w->members[j];
        }
        pl->segment_count = (psimp_index)nls - pl->segment_first;
    }
    return PSIMP_OK;
}

/* ---- contraction of float-degenerate clusters -------------------------------------------- */

/* Vertices that are exactly distinct but closer than a threshold T (nearly concurrent lines)
 * cannot be represented faithfully in doubles: their faces would have zero or negative float
 * area. Such clusters are contracted to one vertex (at the intersection of its most transverse
 * pair of lines), the edges and faces inside them dropped. A cluster whose contraction would
 * create a 2-gon, a repeated edge or two lines sharing two vertices is frozen (left as is) and the
 * others are retried; then T shrinks by 16 (2^-36 down to 2^-52 of R), so a frozen cluster is
 * still contracted at the finer scale where only its float-degenerate core goes. */
#define PSIMP__KIN_CLUSTER (1.0 / 68719476736.0)        /* 2^-36: the coarsest threshold */
#define PSIMP__KIN_CLUSTER_MIN (1.0 / 4503599627370496.0) /* 2^-52: the finest */
#define PSIMP__KIN_SLIVER (1.0 / 1099511627776.0)         /* 2^-40: smallest reach of a sliver */

static psimp_index psimp__kin_hnext(const psimp_partition *p, psimp_index h)
{
    const psimp_partition_face *f = &p->faces[p->halfedges[h].face];
    return h + 1 < f->first + f->count ? h + 1 : f->first;
}
/* A pair of lines (la << 32 | lb) at a contracted vertex v. */
typedef struct psimp__kin_pv { uint64_t key; psimp_index v, pad; } psimp__kin_pv;
static int psimp__kin_cmp_pv(const void *a, const void *b, void *ctx)
{
    const psimp__kin_pv *x = PSIMP__CAST(const psimp__kin_pv *, a), *y = PSIMP__CAST(const psimp__kin_pv *, b);
    (void)ctx;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return (x->v > y->v) - (x->v < y->v);
}
/* Scratch of the contraction; fz per vertex: bit 1 frozen, bits 2, 8 and 16 root of an offending
 * cluster (16: the narrower end of a repeated edge), bit 4 to be frozen. */
typedef struct psimp__kin_ctr {
    psimp_index *cl, *hnew, *fcount, *vnew;
    uint64_t *keys;
    psimp__kin_pv *pairs;
    unsigned char *fz, *lm;     /* lm per line: 1 when it meets another line twice */
    double *ext;                /* per cluster root: extent, -1 for a singleton */
    double T;
    size_t nkeys, npairs, cpairs;
} psimp__kin_ctr;

static int psimp__kin_ctr_unite(psimp__kin_ctr *c, psimp_index a, psimp_index b)
{
    psimp_index x, y;
    if ((c->fz[a] | c->fz[b]) & 1u) return 0;
    x = psimp__kin_find(c->cl, a); y = psimp__kin_find(c->cl, b);
    if (x == y) return 0;
    c->cl[x > y ? x : y] = x < y ? x : y;
    return 1;
}
/* Unites all the vertices of face f when its bounding box is below `times` thresholds; returns
 * 1 when something was united. */
static int psimp__kin_ctr_face(const psimp_partition *p, psimp__kin_ctr *c, psimp_index fi, double times)
{
    const psimp_partition_face *f = &p->faces[fi];
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    psimp_index h;
    int any = 0;
    for (h = f->first; h < f->first + f->count; ++h) {
        const psimp_partition_vertex *v = &p->vertices[p->halfedges[h].origin];
        x0 = v->x < x0 ? v->x : x0; x1 = v->x > x1 ? v->x : x1;
        y0 = v->y < y0 ? v->y : y0; y1 = v->y > y1 ? v->y : y1;
    }
    if (!(x1 - x0 < times * c->T && y1 - y0 < times * c->T)) return 0;
    for (h = f->first + 1; h < f->first + f->count; ++h)
        any |= psimp__kin_ctr_unite(c, p->halfedges[f->first].origin, p->halfedges[h].origin);
    return any;
}
/* Flattens the clusters, marks the internal half-edges (PSIMP_NONE in hnew) and counts what stays
 * of every face. */
static void psimp__kin_ctr_count(const psimp_partition *p, psimp__kin_ctr *c)
{
    size_t i;
    for (i = 0; i < p->vertex_count; ++i) { c->cl[i] = psimp__kin_find(c->cl, (psimp_index)i); c->ext[i] = -1.0; }
    for (i = 0; i < p->vertex_count; ++i) { /* extent of every non-trivial cluster (-1: singleton) */
        const psimp_partition_vertex *a = &p->vertices[i], *b = &p->vertices[c->cl[i]];
        double d = fabs(a->x - b->x) > fabs(a->y - b->y) ? fabs(a->x - b->x) : fabs(a->y - b->y);
        if (c->cl[i] != i && d > c->ext[c->cl[i]]) c->ext[c->cl[i]] = d;
    }
    for (i = 0; i < p->face_count; ++i) c->fcount[i] = 0;
    for (i = 0; i < p->halfedge_count; ++i) {
        psimp_index u = c->cl[p->halfedges[i].origin], v = c->cl[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin];
        c->hnew[i] = u == v ? PSIMP_NONE : 0;
        if (u != v) c->fcount[p->halfedges[i].face]++;
    }
}
/* Clusters by union-find (root = lowest vertex) over edges shorter than T, skipping frozen
 * vertices. Returns 1 when some cluster has two or more vertices. */
static int psimp__kin_ctr_clusters(const psimp_partition *p, psimp__kin_ctr *c)
{
    size_t i;
    int any = 0, round;
    double sliver;
    for (i = 0; i < p->vertex_count; ++i) c->cl[i] = (psimp_index)i;
    for (i = 0; i < p->halfedge_count; ++i) {
        psimp_index o = p->halfedges[i].origin, d = p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin;
        const psimp_partition_vertex *a = &p->vertices[o], *b = &p->vertices[d];
        if (fabs(a->x - b->x) < c->T && fabs(a->y - b->y) < c->T) any |= psimp__kin_ctr_unite(c, o, d);
    }
    if (!any) return 0;
    for (i = 0; i < p->face_count; ++i) (void)psimp__kin_ctr_face(p, c, (psimp_index)i, 4.0);
    /* faces left with 1 or 2 edges (slivers) go whole too, up to 64 T but at least 2^-40 (a
     * sliver may be far longer than the sub-ulp edge that seeds it) */
    sliver = 64.0 * c->T > PSIMP__KIN_SLIVER ? 64.0 : PSIMP__KIN_SLIVER / c->T;
    for (round = 0; round < 4; ++round) {
        int more = 0;
        psimp__kin_ctr_count(p, c);
        for (i = 0; i < p->face_count; ++i)
            if (c->fcount[i] == 1 || c->fcount[i] == 2) more |= psimp__kin_ctr_face(p, c, (psimp_index)i, sliver);
        if (!more) break;
    }
    psimp__kin_ctr_count(p, c);
    return 1;
}
/* Of two offending clusters a, b, marks the wider one (both when as wide) with `bit`, the other
 * with `other`: only the wider one loses its vertices on the offending lines or edges. */
static void psimp__kin_ctr_bad(psimp__kin_ctr *c, psimp_index a, psimp_index b, unsigned bit, unsigned other)
{
    double ea = c->ext[c->cl[a]], eb = c->ext[c->cl[b]];
    c->fz[c->cl[a]] |= (unsigned char)(ea >= eb ? bit : other);
    c->fz[c->cl[b]] |= (unsigned char)(eb >= ea ? bit : other);
}
/* Marks the clusters whose contraction would leave a 2-gon or a repeated edge. */
static psimp_result psimp__kin_ctr_check_edges(void *ac, const psimp_partition *p, psimp__kin_ctr *c)
{
    size_t i, n = 0;
    psimp_result r;
    for (i = 0; i < p->face_count; ++i)
        if (c->fcount[i] == 1 || c->fcount[i] == 2) { /* keep its longest collapsed edge */
            psimp_index h, best = PSIMP_NONE;
            double bl = -1.0;
            for (h = p->faces[i].first; h < p->faces[i].first + p->faces[i].count; ++h) {
                const psimp_partition_vertex *u = &p->vertices[p->halfedges[h].origin];
                const psimp_partition_vertex *v = &p->vertices[p->halfedges[psimp__kin_hnext(p, h)].origin];
                double l = fabs(u->x - v->x) + fabs(u->y - v->y);
                if (c->hnew[h] == PSIMP_NONE && l > bl) { bl = l; best = h; }
            }
            c->fz[p->halfedges[best].origin] |= 4u;
            c->fz[p->halfedges[psimp__kin_hnext(p, best)].origin] |= 4u;
        }
    for (i = 0; i < p->halfedge_count; ++i)
        if (c->hnew[i] != PSIMP_NONE)
            c->keys[n++] = ((uint64_t)c->cl[p->halfedges[i].origin] << 32) |
                           c->cl[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin];
    if ((r = psimp__sort_u64(ac, c->keys, n, sizeof(uint64_t))) != PSIMP_OK) return r;
    for (i = 1; i < n; ++i)
        if (c->keys[i] == c->keys[i - 1]) {
            psimp__kin_ctr_bad(c, (psimp_index)(c->keys[i] >> 32), (psimp_index)(c->keys[i] & 0xFFFFFFFFu), 2u, 16u);
        }
    return PSIMP_OK;
}
/* Marks the clusters where two lines would meet a second time; leaves the sorted unique (vertex,
 * line) incidences in keys[0, nkeys). */
static psimp_result psimp__kin_ctr_check_pairs(void *ac, const psimp_partition *p, psimp__kin_ctr *c)
{
    size_t i, j, n = 0, s;
    psimp_result r;
    for (i = 0; i < p->halfedge_count; ++i)
        if (c->hnew[i] != PSIMP_NONE) {
            c->keys[n++] = ((uint64_t)c->cl[p->halfedges[i].origin] << 32) | p->halfedges[i].line;
            c->keys[n++] = ((uint64_t)c->cl[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin] << 32) |
                           p->halfedges[i].line;
        }
    if ((r = psimp__sort_u64(ac, c->keys, n, sizeof(uint64_t))) != PSIMP_OK) return r;
    for (i = 0, j = 0; i < n; ++i) /* unique (vertex, line) */
        if (j == 0 || c->keys[i] != c->keys[j - 1]) c->keys[j++] = c->keys[i];
    c->nkeys = n = j;
    c->npairs = 0;
    for (s = 0; s < n; s = j) {
        size_t a, b;
        for (j = s; j < n && (c->keys[j] >> 32) == (c->keys[s] >> 32); ++j) {}
        for (a = s; a < j; ++a)
            for (b = a + 1; b < j; ++b) {
                uint32_t la = (uint32_t)c->keys[a], lb = (uint32_t)c->keys[b];
                if (PSIMP__GROW(ac, c->pairs, c->cpairs, c->npairs + 1) != PSIMP_OK) return PSIMP_ERR_OUT_OF_MEMORY;
                c->pairs[c->npairs].key = la < lb ? ((uint64_t)la << 32) | lb : ((uint64_t)lb << 32) | la;
                c->pairs[c->npairs].v = (psimp_index)(c->keys[s] >> 32); c->pairs[c->npairs].pad = 0;
                c->npairs++;
            }
    }
    if ((r = psimp__sort(ac, c->pairs, c->npairs, sizeof(psimp__kin_pv), psimp__kin_cmp_pv, NULL)) != PSIMP_OK) return r;
    for (i = 1; i < c->npairs; ++i)
        if (c->pairs[i].key == c->pairs[i - 1].key) {
            psimp__kin_ctr_bad(c, c->pairs[i].v, c->pairs[i - 1].v, 8u, 0u);
            c->lm[c->pairs[i].key >> 32] = 1; c->lm[(uint32_t)c->pairs[i].key] = 1;
        }
    return PSIMP_OK;
}
/* Freezes the vertices behind the offences (not whole clusters: a chain of tiny faces can unite
 * a whole star, and most of it may still go); *ok = 1 when there was none. Every offence involves
 * a non-trivial cluster, whose vertices are not frozen yet, so every round freezes something. */
static psimp_result psimp__kin_ctr_valid(void *ac, const psimp_partition *p, psimp__kin_ctr *c, int *ok)
{
    size_t i;
    psimp_result r;
    *ok = 0;
    if ((r = psimp__kin_ctr_check_edges(ac, p, c)) != PSIMP_OK) return r;
    if ((r = psimp__kin_ctr_check_pairs(ac, p, c)) != PSIMP_OK) return r;
    for (i = 0; i < p->halfedge_count; ++i) { /* the edges between offending clusters */
        psimp_index o = p->halfedges[i].origin, d = p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin;
        unsigned fo = c->fz[c->cl[o]], fd = c->fz[c->cl[d]];
        if (c->hnew[i] == PSIMP_NONE) continue;
        if ((fo & 2u) && (fd & 18u)) c->fz[o] |= 4u;
        if ((fd & 2u) && (fo & 18u)) c->fz[d] |= 4u;
        if (c->lm[p->halfedges[i].line]) {
            if (fo & 8u) c->fz[o] |= 4u;
            if (fd & 8u) c->fz[d] |= 4u;
        }
    }
    *ok = 1;
    for (i = 0; i < p->vertex_count; ++i)
        if (c->fz[i] & 4u) { c->fz[i] = 1u; *ok = 0; }
    for (i = 0; i < p->vertex_count; ++i) c->fz[i] &= 1u;
    for (i = 0; i < p->line_count; ++i) c->lm[i] = 0;
    return PSIMP_OK;
}
/* Rewrites the partition in place with the clusters contracted (arrays only shrink). The keys
 * still hold the sorted (vertex, line) incidences. */
static void psimp__kin_ctr_apply(psimp_partition *p, psimp__kin_ctr *c, size_t nkeys)
{
    size_t i, nv = 0, nh = 0, nf = 0, f, s, j;
    for (i = 0; i < p->vertex_count; ++i) c->vnew[i] = PSIMP_NONE;
    for (i = 0; i < p->halfedge_count; ++i)
        if (c->hnew[i] != PSIMP_NONE) c->vnew[c->cl[p->halfedges[i].origin]] = 0;
    for (i = 0; i < p->vertex_count; ++i)
        if (c->vnew[i] != PSIMP_NONE) c->vnew[i] = (psimp_index)nv++;
    /* a contracted vertex sits at the meet of its most transverse pair of lines */
    for (s = 0; s < nkeys; s = j) {
        psimp_index v = (psimp_index)(c->keys[s] >> 32), l0 = PSIMP_NONE, l1 = PSIMP_NONE;
        double best = -1.0;
        size_t a, b;
        for (j = s; j < nkeys && (c->keys[j] >> 32) == v; ++j) {}
        for (a = s; a < j; ++a)
            for (b = a + 1; b < j; ++b) {
                psimp_line2 x = p->lines[(uint32_t)c->keys[a]].line, y = p->lines[(uint32_t)c->keys[b]].line;
                double sn = fabs(x.a * y.b - x.b * y.a);
                if (sn > best) { best = sn; l0 = (uint32_t)c->keys[a]; l1 = (uint32_t)c->keys[b]; }
            }
        if (l0 != PSIMP_NONE && !(p->vertices[v].line0 == l0 && p->vertices[v].line1 == l1)) {
            psimp_vec2 e;
            if (psimp_point2_euclid(psimp_line2_meet(p->lines[l0].line, p->lines[l1].line), &e)) {
                p->vertices[v].x = e.x; p->vertices[v].y = e.y;
                p->vertices[v].line0 = l0; p->vertices[v].line1 = l1;
            }
        }
    }
    for (i = 0; i < p->vertex_count; ++i)
        if (c->vnew[i] != PSIMP_NONE) p->vertices[c->vnew[i]] = p->vertices[i];
    for (f = 0; f < p->face_count; ++f) { /* new ids, in face order */
        const psimp_partition_face *fc = &p->faces[f];
        if (c->fcount[f] == 0) continue;
        for (i = fc->first; i < (size_t)fc->first + fc->count; ++i)
            if (c->hnew[i] != PSIMP_NONE) c->hnew[i] = (psimp_index)nh++;
    }
    for (i = 0, nh = 0; i < p->halfedge_count; ++i) {
        psimp_partition_halfedge h = p->halfedges[i];
        if (c->hnew[i] == PSIMP_NONE) continue;
        h.origin = c->vnew[c->cl[h.origin]];
        h.twin = h.twin == PSIMP_NONE ? PSIMP_NONE : c->hnew[h.twin];
        p->halfedges[nh++] = h;
    }
    for (f = 0; f < p->face_count; ++f) {
        psimp_index first = PSIMP_NONE;
        if (c->fcount[f] == 0) continue;
        for (i = p->faces[f].first; i < (size_t)p->faces[f].first + p->faces[f].count && first == PSIMP_NONE; ++i)
            if (c->hnew[i] != PSIMP_NONE) first = c->hnew[i];
        p->faces[nf].first = first; p->faces[nf].count = c->fcount[f];
        for (i = first; i < (size_t)first + c->fcount[f]; ++i) p->halfedges[i].face = (psimp_index)nf;
        nf++;
    }
    p->vertex_count = nv; p->halfedge_count = nh; p->face_count = nf;
}
/* Shrinks one output array from `old` to `now` elements; on failure keeps the old count. */
static psimp_result psimp__kin_shrink(void *ac, void **arr, size_t *count, size_t old, size_t now, size_t elem)
{
    void *q;
    if (now == old) return PSIMP_OK;
    if (now == 0) { psimp__free(ac, *arr, old * elem); *arr = NULL; *count = 0; return PSIMP_OK; }
    q = psimp__realloc(ac, *arr, old * elem, now * elem);
    if (!q) { *count = old; return PSIMP_ERR_OUT_OF_MEMORY; }
    *arr = q; *count = now;
    return PSIMP_OK;
}
/* Applies the contraction and shrinks the arrays to the new counts. */
static psimp_result psimp__kin_ctr_commit(void *ac, psimp_partition *p, psimp__kin_ctr *c)
{
    size_t nv = p->vertex_count, nh = p->halfedge_count, nf = p->face_count, vn, hn, fn;
    void *v, *h, *f;
    psimp_result r;
    psimp__kin_ctr_apply(p, c, c->nkeys);
    vn = p->vertex_count; hn = p->halfedge_count; fn = p->face_count;
    v = p->vertices; h = p->halfedges; f = p->faces;
    p->vertex_count = nv; p->halfedge_count = nh; p->face_count = nf;
    r = psimp__kin_shrink(ac, &v, &p->vertex_count, nv, vn, sizeof(psimp_partition_vertex));
    p->vertices = PSIMP__CAST(psimp_partition_vertex *, v);
    if (r == PSIMP_OK) r = psimp__kin_shrink(ac, &h, &p->halfedge_count, nh, hn, sizeof(psimp_partition_halfedge));
    p->halfedges = PSIMP__CAST(psimp_partition_halfedge *, h);
    if (r == PSIMP_OK) r = psimp__kin_shrink(ac, &f, &p->face_count, nf, fn, sizeof(psimp_partition_face));
    p->faces = PSIMP__CAST(psimp_partition_face *, f);
    return r;
}
/* One level of the contraction, threshold T: freeze offending clusters until the rest is valid. */
static psimp_result psimp__kin_contract_level(void *ac, psimp_partition *p, double T)
{
    psimp__kin_ctr c;
    psimp_result r = PSIMP_OK;
    size_t nv = p->vertex_count, nh = p->halfedge_count, nf = p->face_count, keys = 2 * nh, i;
    int ok = 0, round;
    memset(&c, 0, sizeof(c));
    c.T = T;
    for (i = 0; i < nh; ++i) { /* most partitions have no short edge at all */
        const psimp_partition_vertex *a = &p->vertices[p->halfedges[i].origin];
        const psimp_partition_vertex *b = &p->vertices[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin];
        if (fabs(a->x - b->x) < T && fabs(a->y - b->y) < T) break;
    }
    if (i == nh) return PSIMP_OK;
    c.cl = PSIMP__CAST(psimp_index *, psimp__alloc_array(ac, nv, sizeof(psimp_index)));
    c.vnew = PSIMP__CAST(psimp_index *, psimp__alloc_array(ac, nv, sizeof(psimp_index)));
    c.hnew = PSIMP__CAST(psimp_index *, psimp__alloc_array(ac, nh, sizeof(psimp_index)));
    c.fcount = PSIMP__CAST(psimp_index *, psimp__alloc_array(ac, nf, sizeof(psimp_index)));
    c.keys = PSIMP__CAST(uint64_t *, psimp__alloc_array(ac, keys, sizeof(uint64_t)));
    c.fz = PSIMP__CAST(unsigned char *, psimp__calloc_array(ac, nv, 1));
    c.lm = PSIMP__CAST(unsigned char *, psimp__calloc_array(ac, p->line_count, 1));
    c.ext = PSIMP__CAST(double *, psimp__alloc_array(ac, nv, sizeof(double)));
    if (!c.cl || !c.vnew || !c.hnew || !c.fcount || !c.keys || !c.fz || !c.lm || !c.ext) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    /* every round freezes at least one vertex of a non-trivial cluster, so this terminates */
    for (round = 0; round < 1000 && !ok; ++round) {
        if (!psimp__kin_ctr_clusters(p, &c)) break;
        if ((r = psimp__kin_ctr_valid(ac, p, &c, &ok)) != PSIMP_OK) goto done;
    }
    if (ok) r = psimp__kin_ctr_commit(ac, p, &c);
done:
    psimp__free(ac, c.cl, nv * sizeof(psimp_index));
    psimp__free(ac, c.vnew, nv * sizeof(psimp_index));
    psimp__free(ac, c.hnew, nh * sizeof(psimp_index));
    psimp__free(ac, c.fcount, nf * sizeof(psimp_index));
    psimp__free(ac, c.keys, keys * sizeof(uint64_t));
    psimp__free(ac, c.fz, nv);
    psimp__free(ac, c.lm, p->line_count);
    psimp__free(ac, c.ext, nv * sizeof(double));
    psimp__free(ac, c.pairs, c.cpairs * sizeof(psimp__kin_pv));
    return r;
}
/* Last resort for an edge shorter than an ulp that no contraction could remove (its ends sit on
 * lines that meet again nearby): its end moves a few ulps along the edge's line, away from its
 * origin, on the side that keeps the face (the rest of which is far away in comparison) on the
 * left. Off its other line by a few ulps, far below any tolerance. */
static void psimp__kin_nudge(psimp_partition *p)
{
    size_t i;
    for (i = 0; i < p->halfedge_count; ++i) {
        const psimp_partition_halfedge *he = &p->halfedges[i];
        const psimp_partition_face *f = &p->faces[he->face];
        psimp_partition_vertex *o = &p->vertices[he->origin];
        psimp_partition_vertex *d = &p->vertices[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin];
        double ux = p->lines[he->line].line.b, uy = -p->lines[he->line].line.a, cx = 0.0, cy = 0.0, del;
        psimp_index h;
        if (o == d || o->x != d->x || o->y != d->y) continue;
        for (h = f->first; h < f->first + f->count; ++h) {
            cx += p->vertices[p->halfedges[h].origin].x - o->x;
            cy += p->vertices[p->halfedges[h].origin].y - o->y;
        }
        if (ux * cy - uy * cx < 0.0) { ux = -ux; uy = -uy; }
        del = 8.0 * 2.220446049250313e-16 * (fabs(o->x) + fabs(o->y) + 1e-300);
        d->x = o->x + ux * del; d->y = o->y + uy * del;
    }
}
static psimp_result psimp__kin_contract(void *ac, psimp_partition *p)
{
    double T;
    psimp_result r = PSIMP_OK;
    for (T = PSIMP__KIN_CLUSTER; T >= PSIMP__KIN_CLUSTER_MIN && r == PSIMP_OK; T *= 1.0 / 16.0)
        r = psimp__kin_contract_level(ac, p, T);
    if (r == PSIMP_OK) psimp__kin_nudge(p);
    return r;
}

PSIMP_API psimp_kinetic_options psimp_kinetic_options_default(void)
{
    psimp_kinetic_options o;
    memset(&o, 0, sizeof(o));
    return o;
}

/* "segment N has a NaN or infinite coordinate" without stdio. */
static void psimp__kin_diag_nonfinite(psimp_diag *diag, size_t index)
{
    char msg[64], num[24];
    const char *head = "segment ", *tail = " has a NaN or infinite coordinate";
    size_t n = 0, d = 0, v = index;
    do { num[d++] = (char)('0' + (int)(v % 10)); v /= 10; } while (v && d < sizeof(num));
    memcpy(msg, head, 8); n = 8;
    while (d) msg[n++] = num[--d];
    memcpy(msg + n, tail, strlen(tail) + 1);
    psimp__diag_set(diag, index + 1, index, msg);
}

/* sqrt(a^2 + b^2) without underflow or overflow in the squares. */
static double psimp__kin_hypot(double a, double b)
{
    double x = fabs(a), y = fabs(b), t;
    if (x < y) { t = x; x = y; y = t; }
    if (x == 0.0) return 0.0;
    t = y / x;
    return x * sqrt(1.0 + t * t);
}
/* Frame and snapped box: bbox + margin, centre, half diagonal. Snapping happens in a frame with
 * a power-of-two scale and a round centre, so that world coordinates on a dyadic grid (integers,
 * halves, ...) stay exact and world-exact collinearity and concurrency survive the snapping. */
static void psimp__kin_frame(const psimp_segment2 *s, size_t n, double margin, psimp_partition *out, psimp__kin *k)
{
    double x0 = 0.0, y0 = 0.0, x1 = 0.0, y1 = 0.0, diag, m, cx, cy, sc, unit;
    size_t i;
    int ex;
    if (n == 0) { x0 = y0 = -1.0; x1 = y1 = 1.0; }
    for (i = 0; i < n; ++i) {
        double xa = s[i].x0 < s[i].x1 ? s[i].x0 : s[i].x1, xb = s[i].x0 < s[i].x1 ? s[i].x1 : s[i].x0;
        double ya = s[i].y0 < s[i].y1 ? s[i].y0 : s[i].y1, yb = s[i].y0 < s[i].y1 ? s[i].y1 : s[i].y0;
        if (i == 0 || xa < x0) x0 = xa;
        if (i == 0 || ya < y0) y0 = ya;
        if (i == 0 || xb > x1) x1 = xb;
        if (i == 0 || yb > y1) y1 = yb;
    }
    diag = psimp__kin_hypot(x1 - x0, y1 - y0);
    if (!(diag > 0.0)) diag = 1.0;
    m = margin > 0.0 ? margin : 0.05 * diag;
    x0 -= m; y0 -= m; x1 += m; y1 += m;
    if (!(x1 - x0 > 1e-9 * diag)) { x0 -= 1e-3 * diag; x1 += 1e-3 * diag; }
    if (!(y1 - y0 > 1e-9 * diag)) { y0 -= 1e-3 * diag; y1 += 1e-3 * diag; }
    cx = 0.5 * (x0 + x1); cy = 0.5 * (y0 + y1);
    sc = 0.5 * psimp__kin_hypot(x1 - x0, y1 - y0);
    out->frame.cx = cx; out->frame.cy = cy; out->frame.scale = sc;
    out->box[0] = x0; out->box[1] = y0; out->box[2] = x1; out->box[3] = y1;
    (void)frexp(sc, &ex);
    k->ssc = ldexp(1.0, ex);                 /* sc <= ssc < 2 sc */
    unit = ldexp(1.0, ex - 12);
    k->scx = floor(cx / unit + 0.5) * unit;  /* centre rounded to ssc / 4096 */
    k->scy = floor(cy / unit + 0.5) * unit;
    k->ox = (k->scx - cx) / sc; k->oy = (k->scy - cy) / sc; k->osc = k->ssc / sc;
    k->bx0 = psimp_exact_snap((x0 - k->scx) / k->ssc); k->by0 = psimp_exact_snap((y0 - k->scy) / k->ssc);
    k->bx1 = psimp_exact_snap((x1 - k->scx) / k->ssc); k->by1 = psimp_exact_snap((y1 - k->scy) / k->ssc);
}
static double psimp__kin_clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

static void psimp__kin_free(psimp__kin *k)
{
    psimp__free(k->ac, k->lines, k->nlines * sizeof(psimp__kin_line));
    psimp__free(k->ac, k->pieces, k->nseg * sizeof(psimp__kin_piece));
    psimp__free(k->ac, k->ends, k->nends * sizeof(psimp__kin_end));
    psimp__free(k->ac, k->cell_head, k->gw * k->gh * sizeof(psimp_index));
    psimp__free(k->ac, k->cell_dir, k->gw * k->gh * sizeof(psimp_index));
    psimp__free(k->ac, k->entries, k->centries * sizeof(psimp__kin_entry));
    psimp__free(k->ac, k->line_stamp, k->nlines * sizeof(psimp_index));
    psimp__free(k->ac, k->heap, k->cheap * sizeof(psimp__kin_event));
    psimp__free(k->ac, k->recs, k->crecs * sizeof(psimp__kin_rec));
    psimp__free(k->ac, k->pairs, k->cpairs * sizeof(uint64_t));
}

/* The whole computation; grid_max bounds the grid side (1 gives the all-pairs reference). */
static psimp_result psimp__kin_partition(const psimp_segment2 *segments, size_t segment_count,
                                         const psimp_kinetic_options *opt, psimp_partition *out, psimp_diag *diag,
                                         size_t grid_max)
{
    psimp_kinetic_options o = opt ? *opt : psimp_kinetic_options_default();
    psimp__kin k;
    psimp__kin_work w;
    psimp__kin_bw b;
    psimp_result r = PSIMP_OK;
    size_t i, n = segment_count, skipped = 0, nf = 0;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    memset(&k, 0, sizeof(k)); memset(&w, 0, sizeof(w)); memset(&b, 0, sizeof(b));
    out->alloc_ctx = o.alloc_ctx;
    if ((n && !segments) || o.crossings < 0 || !(o.box_margin >= 0.0) || !(o.crossing_time_threshold >= 0.0) ||
        !psimp__isfinite(o.box_margin) || !psimp__isfinite(o.crossing_time_threshold))
        return PSIMP_ERR_INVALID_ARGUMENT;
    if (n > 0x3FFFFFFFu) return PSIMP_ERR_TOO_LARGE;
    for (i = 0; i < n; ++i) {
        const psimp_segment2 *s = &segments[i];
        if (!psimp__isfinite(s->x0) || !psimp__isfinite(s->y0) || !psimp__isfinite(s->x1) || !psimp__isfinite(s->y1)) {
            psimp__kin_diag_nonfinite(diag, i);
            return PSIMP_ERR_NONFINITE;
        }
        if (o.speeds && !(o.speeds[i] > 0.0 && psimp__isfinite(o.speeds[i]))) return PSIMP_ERR_INVALID_ARGUMENT;
    }
    k.ac = o.alloc_ctx; k.nseg = n; k.K = o.crossings; k.err = PSIMP_OK;
    psimp__kin_frame(segments, n, o.box_margin, out, &k);
    if (!(out->frame.scale > 0.0) || !psimp__isfinite(out->frame.scale * 4.0) || !psimp__isfinite(k.ssc) ||
        !(k.bx1 > k.bx0 && k.by1 > k.by0)) {
        psimp__diag_set(diag, 0, 0, "coordinates too large or too small for the normalized frame");
        memset(out, 0, sizeof(*out));
        return PSIMP_ERR_TOO_LARGE;
    }
    k.thr = o.crossing_time_threshold / k.ssc;
    w.sn = PSIMP__CAST(double *, psimp__alloc_array(k.ac, 4 * n, sizeof(double)));
    w.seg_line = PSIMP__CAST(psimp_index *, psimp__alloc_array(k.ac, n, sizeof(psimp_index)));
    if (n && (!w.sn || !w.seg_line)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < n; ++i) {
        const psimp_segment2 *s = &segments[i];
        double *q = w.sn + 4 * i;
        q[0] = psimp__kin_clamp(psimp_exact_snap((s->x0 - k.scx) / k.ssc), k.bx0, k.bx1);
        q[1] = psimp__kin_clamp(psimp_exact_snap((s->y0 - k.scy) / k.ssc), k.by0, k.by1);
        q[2] = psimp__kin_clamp(psimp_exact_snap((s->x1 - k.scx) / k.ssc), k.bx0, k.bx1);
        q[3] = psimp__kin_clamp(psimp_exact_snap((s->y1 - k.scy) / k.ssc), k.by0, k.by1);
    }
    if ((r = psimp__kin_group_lines(&k, &w, n, &skipped)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_members(&k, &w, n)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_classes(&k, &w)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_pieces(&k, &w, n, o.speeds)) != PSIMP_OK) goto done;
    psimp__kin_init_ends(&k);
    if ((r = psimp__kin_start(&k, grid_max)) != PSIMP_OK) goto done;
    /* the four box corners */
    for (i = 0; i < 4; ++i) psimp__kin_record(&k, (psimp_index)i, (psimp_index)((i + 1) & 3));
    if ((r = psimp__kin_run(&k, &o)) != PSIMP_OK) goto done;
    if (o.progress && o.progress(o.progress_user, "kinetic", 0.9)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if ((r = psimp__kin_vertices(&k, &b)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_edges(&k, &b)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_faces(&k, &b, &nf)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_output_cells(&k, &b, nf, out)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_output_lines(&k, &w, segments, n, out)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_contract(k.ac, out)) != PSIMP_OK) goto done;
    if (o.progress && o.progress(o.progress_user, "kinetic", 1.0)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if (diag) diag->skipped = skipped;
done:
    psimp__kin_bw_free(k.ac, &b);
    psimp__kin_work_free(k.ac, &w, n);
    psimp__kin_free(&k);
    if (r != PSIMP_OK) {
        psimp_partition_free(out);
        memset(out, 0, sizeof(*out));
    }
    return r;
}

PSIMP_API psimp_result psimp_kinetic_partition(const psimp_segment2 *segments, size_t segment_count,
                                               const psimp_kinetic_options *opt, psimp_partition *out,
                                               psimp_diag *diag)
{
    return psimp__kin_partition(segments, segment_count, opt, out, diag, 2048);
}

/* =========================================================================
 * >>simplify   Energy, Riemannian gradient, robust reductions (paper 6, A)  [impl]
 * =========================================================================
 * Per round (Algorithm 1): build the terms from the partition, descend with alpha_k = alpha0 r^k
 * down to alpha_min, then decide reductions and rebuild the partition. Decisions where the paper
 * is silent:
 * - alpha restarts at alpha0 after each whole descent (read literally the pseudo-code never
 *   resets it, so every round after the first would be one step at alpha_min). The algorithm ends
 *   after a whole descent followed by no reduction, once at r and once more at r^(1/2)
 *   (r^(1/4) until 2026-12: measured over four 160-building bench scenes, r^(1/2) takes a
 *   third fewer steps, 12,653 against 19,206, for 6,752 polygons out against 6,744).
 * - triplets come from edges: an edge on line i from a vertex on lines {i, j..} to one on {i, k..}
 *   gives (i, j, k) (linear in size; all pairs along a line would be quadratic), plus (line0,
 *   line1, m) for every extra line m of a vertex; triplets and pairs are sets; box lines take part
 *   but never move and carry no fidelity.
 * - guarded descent: a step turns a line by at most alpha_max / 4 and moves it by at most
 *   epsilon / 4; a line whose step would invert an edge by more than fuse_p, make a corner reflex
 *   or lift a fused point off it retries with half its step twice, then takes no step (each retry
 *   checked only around the lines it moved), so a descent never leaves the partition invalid; a
 *   line that is an extra line of fused points is refitted through them after each step.
 * - reductions: the |det| < eta triplets are classified as in appendix A; besides, edges shorter
 *   than fuse_p = min(d_p, 1e-6) and lines within d_l at a common vertex are fused directly (the
 *   conditions the eta test proves, tested directly, since |det| < 1e-16 is at rounding level).
 *   (b2) never moves a vertex of a convex partition out of the disk (the guard stops it first):
 *   counted, no change. Merges use union-find; the paper's stack runs in passes until two lines
 *   share at most one vertex (points or lines fused, whichever is closer) and no two vertices of a
 *   line are within fuse_p. Only the fusion of an edge shorter than 1e-10 (or inverted) is forced;
 *   every other first decision is optional. The partition is then rebuilt from the face cycles
 *   (collapsed edges, dead vertices, spikes and empty faces dropped; edges split at the vertices
 *   of their line; twins, vertex pairs and coordinates recomputed; extra lines refitted through
 *   fused points until they settle). A merged line keeps the coordinates of its heavier part (the
 *   box line if any), M_f = M_i + M_j and the union of the segments.
 * - a rebuilt partition with invalid spots is redone with the first decisions near them locked
 *   out (and back along the lines the polish refitted far; 8 retries, the locked region growing
 *   by a ring of faces every second retry). If it stays invalid, the lines around the spots left
 *   are put back where the round began (with any line whose neighbourhood that breaks) and the
 *   reductions run once more; those lines are then held still, and those vertices locked, for
 *   the rest of the run (a spot that failed once fails the same way again, and one spot must not
 *   undo the reductions of a whole city). Only if that too fails is the round undone.
 * - beyond the paper, a last pass squares what the descent left near-square: lines meeting within
 *   alpha_max of 90 degrees are grouped and turned onto their group's direction where that keeps
 *   the partition valid (psimp__simplify_square). The descent's guard holds a line next to an
 *   edge that closed, and a line through two fused points cannot turn at all, so on partitions of
 *   detected segments many right angles of the input ended short of exact.
 * - beyond the paper, the right angles of the input stay: lines of a pair within 1e-4 degrees of
 *   90 in the partition given to psimp_simplify only translate for the whole run (segment
 *   extraction squares buildings; the descent was losing those right angles). Right angles the
 *   descent makes are not frozen: two groups squared apart would then stay apart.
 * - beyond the paper, no line leaves its input segments by more than epsilon (or by what it
 *   started a round with, if more): the guard checks the farthest segment end. A line refitted
 *   through fused points follows the lines defining them, a cost the descent does not see; at
 *   lambda1 = 1.2 such a line had turned 15 m off its segments.
 * - beyond the paper, the rounds after the first (and after the first at the slower schedule)
 *   descend only near the last reductions (psimp__simplify_activate): elsewhere a new descent
 *   only shuffled lines about the minimum the last one found. 160-building bench scene: 21 s
 *   to 4.5 s, 2,074 polygons out to 2,059.
 * - beyond the paper, lines meeting within alpha_max of parallel merge when the segments of one
 *   lie within epsilon of the other (psimp__simplify_decide_collinear): a strong
 *   lambda1 closes edges into fused points first, and the pieces of a jittered wall held
 *   through them stayed apart as slivers. The merged line takes coordinates that pass within
 *   epsilon / 8 of every fused point of both, no merge slides a vertex past another, and a merge
 *   whose rebuild is still invalid is locked out on its own.
 * - a rebuild retry whose locks leave as many bad spots as the one before ends the retries. */

/* Fused points must stay fused far below the check tolerance: a flat corner next to a vertex that
 * is r off one of its lines bends by r / edge length, and the check allows 1e-9 rad. */
#define PSIMP__SIMPLIFY_CONCURRENT 1e-12
/* A blocked line halves its step while the fraction left is above this, then takes no step.
 * Measured: 0.25 (two retries) kept every right angle exact on the test scenes; both fewer and
 * more retries left some corners short of 90 degrees on one scene or another. */
#define PSIMP__SIMPLIFY_RETRY 0.25
/* Rebuild retries with growing locks before the last resort (fewer made more rounds, no faster). */
#define PSIMP__SIMPLIFY_ATTEMPTS 8
/* Edges shorter than this (normalized) are zero for the reductions: their fusion is forced, so a
 * rebuild never leaves one (it would be forced again next round, locks or not). */
#define PSIMP__SIMPLIFY_ZERO_EDGE 1e-10
/* Rings of lines around the last reductions that descend in a round after the first (see
 * psimp__simplify_activate). A trade of a little simplification for time, measured (2026-12-15,
 * bench city, default options, 3 rings -> 2 -> 1): 48 scenes of 160 buildings 80,770 -> 81,146
 * -> 81,235 polygons out (interleaved: 26.0 s against 22.8 s for 2 rings; in another run 24.1 s
 * for 2 against 20.8 s for 1); 8 of 500 buildings 42,207 -> 42,258 -> 43,870;
 * 1,750 buildings (two scenes) 18,361 and 18,344 -> 18,412 and 18,494 polygons, 15.6 and 17.4 s
 * -> 11.0 and 11.3 s; 15 L + U buildings x 5 lambda1 the same (17.53 -> 17.54 lines, 2,175 of
 * 2,423 -> 2,196 of 2,425 right angles exact). (Once, on one scene: 1 ring 2,099, 2 rings
 * 2,112, 3 rings 2,059, all rounds whole 2,074.) */
#define PSIMP__SIMPLIFY_RINGS 2
/* Bound on the end passes of near-collinear merges (psimp__simplify_decide_collinear). */
#define PSIMP__SIMPLIFY_END_PASSES 8
/* How far (a fraction of epsilon) the line kept by a near-collinear merge may miss a fused point
 * of the other (psimp__simplify_keeps_fused). Measured (2026-12-15) against fuse_p (1e-6, the
 * bound before): over 15 L + U buildings x 5 lambda1, mean lines out 21.88 to 21.61, right angles
 * exact 84% to 88% of the near-right pairs, a larger lambda1 giving more lines 7 to 9 times in 60
 * (the three test buildings: none); over 24 160-building bench scenes the same polygons out
 * (within 0.3%) except one scene that fuse_p left stuck at 2,453 (1,701 now); 18% more
 * instructions on the bench scene. epsilon / 16 and epsilon / 4: 21.41 and 22.04 lines. */
#define PSIMP__SIMPLIFY_COLLINEAR_FUSED 0.125
/* The descent may shorten an edge to zero but never invert it: an inverted edge is invalid as it
 * is, so its fusion would be forced, and a forced fusion that breaks something nearby could not
 * be left out of the round (the local fallback needs every first decision to be optional). */


typedef struct psimp__simplify_params {
    double lambda1, lambda2, epsilon, sin_amax, lmin2, alpha0, r, alpha_min, d_p, d_l, eta, radius;
    double fuse_p, fuse_l; /* direct tests: d_p capped at 1e-6, d_l */
    double max_turn, max_move; /* trust region of one line step (radians, normalized length) */
    int max_rounds;
} psimp__simplify_params;

PSIMP_API psimp_simplify_options psimp_simplify_options_default(void)
{
    psimp_simplify_options o;
    memset(&o, 0, sizeof(o));
    o.lambda1 = 0.6;
    o.lambda2 = 20.0;
    o.epsilon = 0.5;
    o.alpha_max = 5.0;
    o.l_min = 1.0;
    o.alpha0 = 0.5;
    o.r = 0.8;
    o.alpha_min = 1e-13;
    o.d_p = 1e-5;
    o.d_l = 1e-5;
    o.max_rounds = 400;
    return o;
}

PSIMP_API double psimp_simplify_eta(double d_p, double d_l, double radius)
{
    return d_p * d_l * d_l / (5.0 * (1.0 + radius * radius));
}

/* The one place where world-unit options become normalized-frame parameters (scale s: lengths
 * divide by s, E_world = s^2 E_normalized, so lambda1 / s and lambda2 / s^2). */
static psimp_result psimp__simplify_params_make(const psimp_simplify_options *o, const psimp_partition *p,
                                                psimp__simplify_params *pr)
{
    psimp_simplify_options d = psimp_simplify_options_default();
    double s = p->frame.scale, rad = 1.0, cx[2], cy[2];
    int i, j;
    if (!(s > 0.0) || !psimp__isfinite(s)) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!o) o = &d;
    if (!(o->lambda1 >= 0.0) || !(o->lambda2 >= 0.0) || !psimp__isfinite(o->lambda1) ||
        !psimp__isfinite(o->lambda2) || !psimp__isfinite(o->epsilon) || !psimp__isfinite(o->alpha_max) ||
        !psimp__isfinite(o->l_min) || !psimp__isfinite(o->alpha0) || !psimp__isfinite(o->r) ||
        !psimp__isfinite(o->alpha_min) || !psimp__isfinite(o->d_p) || !psimp__isfinite(o->d_l))
        return PSIMP_ERR_INVALID_ARGUMENT;
    pr->lambda1 = o->lambda1 / s;
    pr->lambda2 = o->lambda2 / (s * s);
    pr->epsilon = (o->epsilon > 0.0 ? o->epsilon : d.epsilon) / s;
    pr->sin_amax = sin((o->alpha_max > 0.0 ? o->alpha_max : d.alpha_max) * 3.14159265358979323846 / 180.0);
    pr->lmin2 = (o->l_min > 0.0 ? o->l_min : d.l_min) / s;
    pr->lmin2 *= pr->lmin2;
    pr->alpha0 = o->alpha0 > 0.0 ? o->alpha0 : d.alpha0;
    pr->r = (o->r > 0.0 && o->r < 1.0) ? o->r : d.r;
    pr->alpha_min = o->alpha_min > 0.0 ? o->alpha_min : d.alpha_min;
    pr->d_p = o->d_p > 0.0 ? o->d_p : d.d_p;
    pr->d_l = o->d_l > 0.0 ? o->d_l : d.d_l;
    pr->max_rounds = o->max_rounds > 0 ? o->max_rounds : d.max_rounds;
    /* R: the normalized box must fit the disk; it does for frames made as documented (R = 1) */
    cx[0] = (p->box[0] - p->frame.cx) / s; cx[1] = (p->box[2] - p->frame.cx) / s;
    cy[0] = (p->box[1] - p->frame.cy) / s; cy[1] = (p->box[3] - p->frame.cy) / s;
    for (i = 0; i < 2; ++i)
        for (j = 0; j < 2; ++j)
            if (sqrt(cx[i] * cx[i] + cy[j] * cy[j]) > rad) rad = sqrt(cx[i] * cx[i] + cy[j] * cy[j]);
    pr->radius = rad;
    pr->eta = psimp_simplify_eta(pr->d_p, pr->d_l, rad);
    /* A point fused at distance d moves its extra lines by about d when they are refitted through
     * it, and so the vertices those lines define: 1e-6 keeps that far below feature sizes, while
     * edges much shorter than that bend flat corners beyond the check's 1e-9 rad by rounding. */
    pr->fuse_p = pr->d_p < 1e-6 ? pr->d_p : 1e-6;
    /* a line fused within d_l moves the vertices defined by it, which stay exact (recomputed);
     * only vertices where it is an extra line would be left off it, and the rebuild checks
     * catch those (the fusion is then retried without them) */
    pr->fuse_l = pr->d_l;
    pr->max_turn = 0.25 * asin(pr->sin_amax);
    pr->max_move = 0.25 * pr->epsilon;
    return PSIMP_OK;
}

/* ---- one line: metric, gradient, step (eq. 10-12) ----------------------- */

/* psimp_simplify_line_gradient on raw coordinates; inline, the descent calls it per line and step. */
static inline int psimp__simplify_gradient(const double *l, const double m[6], const double dv[3], double g[3])
{
    double a = l[0], b = l[1], A, B, C, det, d1, d2, g1, g2;
    int ok = 1;
    A = b * b * m[0] - 2.0 * a * b * m[1] + a * a * m[3]; /* u1 M u1, u1 = (-b, a, 0) */
    B = -b * m[2] + a * m[4];                             /* u1 M e3 */
    C = m[5];                                             /* e3 M e3 */
    d1 = -b * dv[0] + a * dv[1];                          /* D' = D U */
    d2 = dv[2];
    det = A * C - B * B;
    if (!(det > 1e-300 * (A * C > 1.0 ? A * C : 1.0)) || !psimp__isfinite(det)) {
        g1 = d1; g2 = d2; ok = 0;
    } else {
        g1 = (C * d1 - B * d2) / det;
        g2 = (A * d2 - B * d1) / det;
    }
    g[0] = -b * g1;
    g[1] = a * g1;
    g[2] = g2;
    return ok;
}

PSIMP_API int psimp_simplify_line_gradient(psimp_line2 l, const double m[6], const double dv[3], double g[3])
{
    double x[3];
    x[0] = l.a; x[1] = l.b; x[2] = l.c;
    return psimp__simplify_gradient(x, m, dv, g);
}

/* l - alpha g renormalized (eq. 12) into out; 0 and out untouched when (a, b) vanishes or is not
 * finite. Inline: the descent's line update. */
static inline int psimp__simplify_update(const double *l, const double *g, double alpha, double *out)
{
    double a = l[0] - alpha * g[0], b = l[1] - alpha * g[1], c = l[2] - alpha * g[2], n = sqrt(a * a + b * b);
    if (!(n > 0.0 && psimp__isfinite(n))) return 0;
    out[0] = a / n; out[1] = b / n; out[2] = c / n;
    return 1;
}

PSIMP_API psimp_line2 psimp_simplify_line_step(psimp_line2 l, const double g[3], double alpha)
{
    psimp_line2 r = {0.0, 0.0, 0.0};
    double x[3], y[3];
    x[0] = l.a; x[1] = l.b; x[2] = l.c;
    if (psimp__simplify_update(x, g, alpha, y)) { r.a = y[0]; r.b = y[1]; r.c = y[2]; }
    return r;
}

static double psimp__simplify_line_dist(const double *x, const double *y)
{
    double m = (x[0] - y[0]) * (x[0] - y[0]) + (x[1] - y[1]) * (x[1] - y[1]) + (x[2] - y[2]) * (x[2] - y[2]);
    double q = (x[0] + y[0]) * (x[0] + y[0]) + (x[1] + y[1]) * (x[1] + y[1]) + (x[2] + y[2]) * (x[2] + y[2]);
    return sqrt(m < q ? m : q);
}

static psimp_line2 psimp__simplify_L(const double *x)
{
    psimp_line2 l;
    l.a = x[0]; l.b = x[1]; l.c = x[2];
    return l;
}

PSIMP_API int psimp_simplify_classify(psimp_line2 li, psimp_line2 lj, psimp_line2 lk, double d_p, double d_l,
                                      double radius)
{
    double xi[3], xj[3], xk[3], ux, uy, vx, vy;
    psimp_point2 pij, pik;
    xi[0] = li.a; xi[1] = li.b; xi[2] = li.c;
    xj[0] = lj.a; xj[1] = lj.b; xj[2] = lj.c;
    xk[0] = lk.a; xk[1] = lk.b; xk[2] = lk.c;
    if (psimp__simplify_line_dist(xi, xj) < d_l) return PSIMP_REDUCE_LINES_IJ;
    if (psimp__simplify_line_dist(xi, xk) < d_l) return PSIMP_REDUCE_LINES_IK;
    if (psimp__simplify_line_dist(xj, xk) < d_l) return PSIMP_REDUCE_LINES_JK;
    pij = psimp_line2_meet(li, lj);
    pik = psimp_line2_meet(li, lk);
    if (pij.w != 0.0 && pik.w != 0.0) {
        ux = pij.x / pij.w; uy = pij.y / pij.w;
        vx = pik.x / pik.w; vy = pik.y / pik.w;
        if (psimp__isfinite(ux) && psimp__isfinite(uy) && psimp__isfinite(vx) && psimp__isfinite(vy) &&
            (ux - vx) * (ux - vx) + (uy - vy) * (uy - vy) < d_p * d_p)
            return PSIMP_REDUCE_POINTS;
    }
    if (pij.x * pij.x + pij.y * pij.y > radius * radius * pij.w * pij.w ||
        pik.x * pik.x + pik.y * pik.y > radius * radius * pik.w * pik.w)
        return PSIMP_REDUCE_OUTSIDE;
    return PSIMP_REDUCE_NONE;
}

/* ---- terms of the energy -------------------------------------------------- */

/* A half-edge as the guard sees it, in one place: origin u, destination d, its line li and the
 * line lp of the half-edge before it in its face; s, sp: +1 when the half-edge (the one before)
 * runs along its line's direction (b, -a), else -1; first: 1 when it has no twin or comes before
 * its twin (the half-edge that stands for the edge). */
typedef struct psimp__simplify_he { psimp_index u, d, li, lp; signed char s, sp, first, pad; } psimp__simplify_he;

/* Per-round working state over the current partition (normalized frame). */
typedef struct psimp__simplify_work {
    void *ctx;
    size_t nl, nv, nh;
    double *L, *L0, *M, *D, *G, *P, *step;
    psimp__simplify_he *he;  /* per half-edge: its ends, lines and travel signs */
    unsigned char *mark;     /* lines touched by an invalid element (guard) */
    unsigned char *fixed;    /* box lines: they never move and carry no fidelity */
    const unsigned char *hold; /* lines held still this round (near spots a rebuild broke), or NULL */
    unsigned char *fixdir;   /* lines that only translate this round (right angles kept), or NULL */
    double *fidlim;          /* per line: farthest its segment ends may lie (normalized), or NULL */
    double *cen;             /* with fidlim, 2 per line: m02 / m22, m12 / m22 (the trust region's centre) */
    double *far;             /* with fidlim, 5 per line: the farthest segment end from the line as it
                                was when last measured, those coordinates, and the largest |x|, |y|
                                of its segment ends (psimp__simplify_check_fidelity) */
    psimp_index *vl_first;   /* vertex -> its distinct lines: vl[vl_first[v] .. vl_first[v + 1]) */
    psimp_index *vl;
    size_t vl_cap;
    psimp_index *tri;        /* 3 per triplet, sorted and unique */
    size_t ntri, tri_cap;
    psimp_index *pair;       /* 2 per pair */
    size_t npair, pair_cap;
    psimp_index *xl_first;   /* line -> vertices where it is an extra line (not line0/line1) */
    psimp_index *xl;
    size_t xl_cap;
    psimp_index *xlist;      /* the lines (active ones, in a local round) with such vertices, no box
                                line: the ones a step may refit, ascending */
    size_t nxlist;
    /* local guard: line -> vertices it defines, vertex -> incident half-edges */
    psimp_index *ld_first, *ld, *vh_first, *vh;
    size_t ld_cap, vh_cap;
    /* what the guard checks (psimp__simplify_guard_lists): vsig[v] = +1 or -1 when every corner
     * at v is between its two lines, convex while vsig[v] times their cross product stays above
     * -1e-12 (checked with the position), 2 when v's corners are checked one by one (corner
     * lists them), 0 when v has no corner; elen: one half-edge per edge (a half-edge and its twin
     * have the same length) */
    signed char *vsig;
    psimp_index *elen, *corner, *xv; /* xv: the vertices with extra lines (fused points) */
    size_t nelen, ncorner, nxv;
    double *cur;             /* fraction of its step each line takes */
    double *lastcur;         /* the fraction each line ended its last try with (1 at first); 0: it
                                took nothing, and then tries only every other step */
    unsigned tick;           /* steps taken this round */
    psimp_index *act;        /* the lines that descend this round, or NULL: all (psimp__simplify_activate) */
    psimp_index *act_tri, *act_pair; /* the triplets and pairs with an active line in them */
    size_t nact, nact_tri, nact_pair;
    psimp_index *reg_v, *reg_len, *reg_corner, *reg_xv; /* with act: what the guard checks every
                                  step (the vertices on active lines, the edges and listed corners
                                  at them, those vertices with extra lines) */
    size_t nreg_v, nreg_len, nreg_corner, nreg_xv;
    psimp_index *mlist, *clist, *clist2, *vlist; /* marked lines, changed lines, touched vertices */
    size_t nm;
    unsigned *lstamp, *vstamp;
    unsigned stamp;
} psimp__simplify_work;

static void psimp__simplify_work_free(psimp__simplify_work *w)
{
    void *c = w->ctx;
    psimp__free(c, w->L, w->nl * 3 * sizeof(double));
    psimp__free(c, w->L0, w->nl * 3 * sizeof(double));
    psimp__free(c, w->M, w->nl * 6 * sizeof(double));
    psimp__free(c, w->D, w->nl * 3 * sizeof(double));
    psimp__free(c, w->G, w->nl * 3 * sizeof(double));
    psimp__free(c, w->step, w->nl * sizeof(double));
    psimp__free(c, w->mark, w->nl);
    psimp__free(c, w->fixed, w->nl);
    psimp__free(c, w->fixdir, w->nl ? w->nl : 1);
    psimp__free(c, w->fidlim, (w->nl ? w->nl : 1) * sizeof(double));
    psimp__free(c, w->cen, (w->nl ? w->nl : 1) * 2 * sizeof(double));
    psimp__free(c, w->far, (w->nl ? w->nl : 1) * 5 * sizeof(double));
    psimp__free(c, w->P, w->nv * 2 * sizeof(double));
    psimp__free(c, w->vl_first, (w->nv + 1) * sizeof(psimp_index));
    psimp__free(c, w->vl, w->vl_cap * sizeof(psimp_index));
    psimp__free(c, w->he, w->nh * sizeof(psimp__simplify_he));
    psimp__free(c, w->tri, w->tri_cap * 3 * sizeof(psimp_index));
    psimp__free(c, w->pair, w->pair_cap * 2 * sizeof(psimp_index));
    psimp__free(c, w->xl_first, (w->nl + 1) * sizeof(psimp_index));
    psimp__free(c, w->xl, w->xl_cap * sizeof(psimp_index));
    psimp__free(c, w->xlist, (w->nl ? w->nl : 1) * sizeof(psimp_index));
    psimp__free(c, w->ld_first, (w->nl + 1) * sizeof(psimp_index));
    psimp__free(c, w->ld, w->ld_cap * sizeof(psimp_index));
    psimp__free(c, w->vh_first, (w->nv + 1) * sizeof(psimp_index));
    psimp__free(c, w->vh, w->vh_cap * sizeof(psimp_index));
    psimp__free(c, w->vsig, w->nv ? w->nv : 1);
    psimp__free(c, w->elen, (w->nh ? w->nh : 1) * sizeof(psimp_index));
    psimp__free(c, w->corner, (w->nh ? w->nh : 1) * sizeof(psimp_index));
    psimp__free(c, w->xv, (w->nv ? w->nv : 1) * sizeof(psimp_index));
    psimp__free(c, w->cur, w->nl * sizeof(double));
    psimp__free(c, w->lastcur, (w->nl ? w->nl : 1) * sizeof(double));
    psimp__free(c, w->act, (w->nl ? w->nl : 1) * sizeof(psimp_index));
    psimp__free(c, w->act_tri, (w->ntri ? w->ntri : 1) * sizeof(psimp_index));
    psimp__free(c, w->act_pair, (w->npair ? w->npair : 1) * sizeof(psimp_index));
    psimp__free(c, w->reg_v, (w->nv ? w->nv : 1) * sizeof(psimp_index));
    psimp__free(c, w->reg_len, (w->nh ? w->nh : 1) * sizeof(psimp_index));
    psimp__free(c, w->reg_corner, (w->nh ? w->nh : 1) * sizeof(psimp_index));
    psimp__free(c, w->reg_xv, (w->nv ? w->nv : 1) * sizeof(psimp_index));
    psimp__free(c, w->mlist, w->nl * sizeof(psimp_index));
    psimp__free(c, w->clist, w->nl * sizeof(psimp_index));
    psimp__free(c, w->clist2, w->nl * sizeof(psimp_index));
    psimp__free(c, w->vlist, w->nv * sizeof(psimp_index));
    psimp__free(c, w->lstamp, w->nl * sizeof(unsigned));
    psimp__free(c, w->vstamp, w->nv * sizeof(unsigned));
    memset(w, 0, sizeof(*w));
    w->ctx = c;
}

/* Distinct values per key, sorted: keys[i] in [0, n). first has n + 1 entries. sorted: the
 * values of each key come in ascending order already (no sort). */
static psimp_result psimp__simplify_csr(void *ctx, size_t n, const psimp_index *keys, const psimp_index *vals,
                                        size_t m, psimp_index **out_first, psimp_index **out_items, size_t *out_cap,
                                        int sorted)
{
    psimp_index *first, *items, *fill;
    size_t i, k;
    *out_first = NULL; *out_items = NULL; *out_cap = 0;
    first = PSIMP__CAST(psimp_index *, psimp__calloc_array(ctx, n + 1, sizeof(psimp_index)));
    items = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, m ? m : 1, sizeof(psimp_index)));
    fill = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, n + 1, sizeof(psimp_index)));
    if (!first || !items || !fill) {
        psimp__free(ctx, first, (n + 1) * sizeof(psimp_index));
        psimp__free(ctx, items, (m ? m : 1) * sizeof(psimp_index));
        psimp__free(ctx, fill, (n + 1) * sizeof(psimp_index));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < m; ++i) first[keys[i] + 1]++;
    for (k = 0; k < n; ++k) first[k + 1] += first[k];
    memcpy(fill, first, (n + 1) * sizeof(psimp_index));
    for (i = 0; i < m; ++i) items[fill[keys[i]]++] = vals[i];
    /* sort each run (short: insertion sort), then compact unique values in place */
    for (k = 0, i = 0; k < n; ++k) {
        size_t a = first[k], b = first[k + 1], x, y;
        for (x = a + 1; x < b && !sorted; ++x) {
            psimp_index t = items[x];
            for (y = x; y > a && items[y - 1] > t; --y) items[y] = items[y - 1];
            items[y] = t;
        }
        first[k] = (psimp_index)i;
        for (x = a; x < b; ++x)
            if (x == a || items[x] != items[x - 1]) items[i++] = items[x];
    }
    first[n] = (psimp_index)i;
    psimp__free(ctx, fill, (n + 1) * sizeof(psimp_index));
    *out_first = first; *out_items = items; *out_cap = m ? m : 1;
    return PSIMP_OK;
}

static int psimp__simplify_cmp_tri(const void *x, const void *y, void *ctx)
{
    const psimp_index *a = (const psimp_index *)x, *b = (const psimp_index *)y;
    size_t k, n = *(const size_t *)ctx;
    for (k = 0; k < n; ++k)
        if (a[k] != b[k]) return a[k] < b[k] ? -1 : 1;
    return 0;
}

static void psimp__simplify_sort3(psimp_index *t)
{
    psimp_index x;
    if (t[0] > t[1]) { x = t[0]; t[0] = t[1]; t[1] = x; }
    if (t[1] > t[2]) { x = t[1]; t[1] = t[2]; t[2] = x; }
    if (t[0] > t[1]) { x = t[0]; t[0] = t[1]; t[1] = x; }
}

static psimp_result psimp__simplify_push(void *ctx, psimp_index **arr, size_t *count, size_t *cap, size_t width,
                                         const psimp_index *v)
{
    if (*count + 1 > *cap) {
        size_t nc = *cap ? *cap * 2 : 64, bytes;
        void *q;
        if (!psimp__size_mul(nc, width * sizeof(psimp_index), &bytes)) return PSIMP_ERR_TOO_LARGE;
        q = psimp__realloc(ctx, *arr, *cap * width * sizeof(psimp_index), bytes);
        if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
        *arr = PSIMP__CAST(psimp_index *, q);
        *cap = nc;
    }
    memcpy(*arr + *count * width, v, width * sizeof(psimp_index));
    ++*count;
    return PSIMP_OK;
}

/* Sorts and deduplicates an array of `count` tuples of `width` indices: pairs, and triplets of
 * indices below 2^21, packed into one u64 key each (same order) for the radix sort. */
static psimp_result psimp__simplify_unique(void *ctx, psimp_index *arr, size_t *count, size_t width)
{
    size_t i, k = 0, n = *count;
    psimp_result r;
    int packed = (width == 2 || width == 3) && n > 1;
    for (i = 0; i < n * width && packed && width == 3; ++i) packed = arr[i] < ((psimp_index)1 << 21);
    if (packed) {
        uint64_t *key = PSIMP__CAST(uint64_t *, psimp__alloc_array(ctx, n, sizeof(uint64_t)));
        if (!key) return PSIMP_ERR_OUT_OF_MEMORY;
        for (i = 0; i < n; ++i)
            key[i] = width == 2 ? ((uint64_t)arr[2 * i] << 32) | arr[2 * i + 1]
                                : ((uint64_t)arr[3 * i] << 42) | ((uint64_t)arr[3 * i + 1] << 21) | arr[3 * i + 2];
        if ((r = psimp__sort_u64(ctx, key, n, sizeof(uint64_t))) == PSIMP_OK) {
            for (i = 0; i < n; ++i)
                if (k == 0 || key[i] != key[k - 1]) key[k++] = key[i];
            for (i = 0; i < k; ++i) {
                if (width == 2) { arr[2 * i] = (psimp_index)(key[i] >> 32); arr[2 * i + 1] = (psimp_index)(key[i] & 0xFFFFFFFFu); }
                else {
                    arr[3 * i] = (psimp_index)(key[i] >> 42);
                    arr[3 * i + 1] = (psimp_index)((key[i] >> 21) & 0x1FFFFFu);
                    arr[3 * i + 2] = (psimp_index)(key[i] & 0x1FFFFFu);
                }
            }
            *count = k;
        }
        psimp__free(ctx, key, n * sizeof(uint64_t));
        return r;
    }
    r = psimp__sort(ctx, arr, *count, width * sizeof(psimp_index), psimp__simplify_cmp_tri, &width);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < *count; ++i)
        if (k == 0 || psimp__simplify_cmp_tri(arr + i * width, arr + (k - 1) * width, &width) != 0)
            memmove(arr + (k++) * width, arr + i * width, width * sizeof(psimp_index));
    *count = k;
    return PSIMP_OK;
}

static psimp_index psimp__simplify_next(const psimp_partition *p, size_t h)
{
    const psimp_partition_face *f = &p->faces[p->halfedges[h].face];
    return (psimp_index)((h + 1 < (size_t)f->first + f->count) ? h + 1 : f->first);
}

/* The guard's lists (see vsig in psimp__simplify_work). At a vertex of two lines every corner
 * is between those two lines, and its turn is +-(their cross product) to the bit (the product
 * of the same two coordinates in either order): the corners there are checked once, with the
 * position, not once per half-edge. Needs he and vl. */
static psimp_result psimp__simplify_guard_lists(const psimp_partition *p, psimp__simplify_work *w)
{
    size_t h, nh = w->nh;
    w->vsig = PSIMP__CAST(signed char *, psimp__calloc_array(w->ctx, w->nv ? w->nv : 1, 1));
    w->elen = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, nh ? nh : 1, sizeof(psimp_index)));
    w->corner = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, nh ? nh : 1, sizeof(psimp_index)));
    w->xv = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, w->nv ? w->nv : 1, sizeof(psimp_index)));
    if (!w->vsig || !w->elen || !w->corner || !w->xv) return PSIMP_ERR_OUT_OF_MEMORY;
    w->nelen = w->ncorner = w->nxv = 0;
    for (h = 0; h < w->nv; ++h)
        if (w->vl_first[h + 1] - w->vl_first[h] > 2) w->xv[w->nxv++] = (psimp_index)h;
    for (h = 0; h < nh; ++h) {
        const psimp__simplify_he *e = &w->he[h];
        psimp_index u = e->u, l0 = p->vertices[u].line0, l1 = p->vertices[u].line1;
        signed char c;
        if (e->first) w->elen[w->nelen++] = (psimp_index)h;
        if (e->li == e->lp || w->vsig[u] == 2) continue;
        if (w->vl_first[u + 1] - w->vl_first[u] != 2 || !((e->lp == l0 && e->li == l1) || (e->lp == l1 && e->li == l0))) {
            w->vsig[u] = 2;
            continue;
        }
        c = (signed char)(e->sp * e->s * (e->lp == l0 ? 1 : -1));
        if (w->vsig[u] == 0) w->vsig[u] = c;
        else if (w->vsig[u] != c) w->vsig[u] = 2;
    }
    for (h = 0; h < nh; ++h)
        if (w->he[h].li != w->he[h].lp && w->vsig[w->he[h].u] == 2) w->corner[w->ncorner++] = (psimp_index)h;
    return PSIMP_OK;
}

/* Incidences, triplets and pairs of the current partition. */
static psimp_result psimp__simplify_terms(const psimp_partition *p, psimp__simplify_work *w, int energy_terms)
{
    void *ctx = w->ctx;
    psimp_index *keys = NULL, *vals = NULL, t[3];
    size_t h, v, m = 2 * p->halfedge_count, a, b, mk = m > 2 * p->vertex_count ? m : 2 * p->vertex_count;
    psimp_result r = PSIMP_OK;
    keys = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, mk ? mk : 1, sizeof(psimp_index)));
    vals = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, mk ? mk : 1, sizeof(psimp_index)));
    if (!keys || !vals) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (h = 0, m = 0; h < p->halfedge_count; ++h) { /* each edge once: its twin gives the same pair */
        if (!w->he[h].first) continue;
        keys[m] = p->halfedges[h].origin; vals[m++] = p->halfedges[h].line;
        keys[m] = w->he[h].d; vals[m++] = p->halfedges[h].line;
    }
    if ((r = psimp__simplify_csr(ctx, p->vertex_count, keys, vals, m, &w->vl_first, &w->vl, &w->vl_cap, 0)) != PSIMP_OK)
        goto done;
    for (h = 0; h < p->halfedge_count && r == PSIMP_OK && energy_terms; ++h) {
        psimp_index i = p->halfedges[h].line, u = p->halfedges[h].origin, d = w->he[h].d;
        if (p->halfedges[h].twin != PSIMP_NONE && p->halfedges[h].twin < h) continue;
        for (a = w->vl_first[u]; a < w->vl_first[u + 1] && r == PSIMP_OK; ++a)
            for (b = w->vl_first[d]; b < w->vl_first[d + 1]; ++b) {
                if (w->vl[a] == i || w->vl[b] == i || w->vl[a] == w->vl[b]) continue;
                t[0] = i; t[1] = w->vl[a]; t[2] = w->vl[b];
                psimp__simplify_sort3(t);
                if ((r = psimp__simplify_push(ctx, &w->tri, &w->ntri, &w->tri_cap, 3, t)) != PSIMP_OK) break;
            }
    }
    for (v = 0; v < p->vertex_count && r == PSIMP_OK && energy_terms; ++v) {
        psimp_index l0 = p->vertices[v].line0, l1 = p->vertices[v].line1;
        for (a = w->vl_first[v]; a < w->vl_first[v + 1] && r == PSIMP_OK; ++a) {
            if (w->vl[a] != l0 && w->vl[a] != l1) {
                t[0] = l0; t[1] = l1; t[2] = w->vl[a];
                psimp__simplify_sort3(t);
                if ((r = psimp__simplify_push(ctx, &w->tri, &w->ntri, &w->tri_cap, 3, t)) != PSIMP_OK) break;
            }
            for (b = a + 1; b < w->vl_first[v + 1]; ++b) {
                t[0] = w->vl[a]; t[1] = w->vl[b];
                if ((r = psimp__simplify_push(ctx, &w->pair, &w->npair, &w->pair_cap, 2, t)) != PSIMP_OK) break;
            }
        }
    }
    if (r == PSIMP_OK) r = psimp__simplify_unique(ctx, w->tri, &w->ntri, 3);
    if (r == PSIMP_OK) r = psimp__simplify_unique(ctx, w->pair, &w->npair, 2);
    if (r == PSIMP_OK) { /* extra incidences, line -> vertex (keys and vals reused) */
        size_t n = 0;
        for (v = 0; v < p->vertex_count; ++v)
            for (a = w->vl_first[v]; a < w->vl_first[v + 1]; ++a)
                if (w->vl[a] != p->vertices[v].line0 && w->vl[a] != p->vertices[v].line1) {
                    keys[n] = w->vl[a];
                    vals[n++] = (psimp_index)v;
                }
        r = psimp__simplify_csr(ctx, p->line_count, keys, vals, n, &w->xl_first, &w->xl, &w->xl_cap, 1);
    }
    if (r == PSIMP_OK) {
        w->xlist = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, p->line_count ? p->line_count : 1, sizeof(psimp_index)));
        if (!w->xlist) r = PSIMP_ERR_OUT_OF_MEMORY;
        for (h = 0, w->nxlist = 0; h < p->line_count && r == PSIMP_OK; ++h)
            if (w->xl_first[h + 1] > w->xl_first[h] && !p->lines[h].is_boundary) w->xlist[w->nxlist++] = (psimp_index)h;
    }
    if (r == PSIMP_OK) { /* line -> vertices it defines */
        for (v = 0; v < p->vertex_count; ++v) {
            keys[2 * v] = p->vertices[v].line0; vals[2 * v] = (psimp_index)v;
            keys[2 * v + 1] = p->vertices[v].line1; vals[2 * v + 1] = (psimp_index)v;
        }
        r = psimp__simplify_csr(ctx, p->line_count, keys, vals, 2 * p->vertex_count, &w->ld_first, &w->ld, &w->ld_cap, 1);
    }
    if (r == PSIMP_OK && energy_terms) { /* vertex -> half-edges that start there, and those without
                                          * a twin (the box side) that end there: every edge at the
                                          * vertex, every corner (the guard's; the polish has none) */
        size_t n = 0;
        for (h = 0; h < p->halfedge_count; ++h) {
            keys[n] = p->halfedges[h].origin; vals[n++] = (psimp_index)h;
            if (p->halfedges[h].twin == PSIMP_NONE) { keys[n] = w->he[h].d; vals[n++] = (psimp_index)h; }
        }
        r = psimp__simplify_csr(ctx, p->vertex_count, keys, vals, n, &w->vh_first, &w->vh, &w->vh_cap, 1);
    }
    if (r == PSIMP_OK && energy_terms) r = psimp__simplify_guard_lists(p, w);
done:
    psimp__free(ctx, keys, (mk ? mk : 1) * sizeof(psimp_index));
    psimp__free(ctx, vals, (mk ? mk : 1) * sizeof(psimp_index));
    return r;
}

/* Allocates the work arrays and fills lines, metrics, positions, incidences, half-edge signs and,
 * when energy_terms, the triplets and pairs of the energy. */
/* Distance (normalized) of the farthest end of line i's input segments from L. */
static double psimp__simplify_farthest(const psimp_partition *p, const double *L, size_t i)
{
    const psimp_partition_line *ln = &p->lines[i];
    double worst = 0.0, s = p->frame.scale, cx = p->frame.cx, cy = p->frame.cy;
    size_t k;
    for (k = 0; k < ln->segment_count; ++k) {
        const psimp_segment2 *g = &p->segments[p->line_segments[ln->segment_first + k]];
        double d0 = fabs(L[0] * ((g->x0 - cx) / s) + L[1] * ((g->y0 - cy) / s) + L[2]);
        double d1 = fabs(L[0] * ((g->x1 - cx) / s) + L[1] * ((g->y1 - cy) / s) + L[2]);
        if (d0 > worst) worst = d0;
        if (d1 > worst) worst = d1;
    }
    return worst;
}

static psimp_result psimp__simplify_work_init(const psimp_partition *p, const psimp__simplify_params *pr,
                                              psimp__simplify_work *w, int energy_terms)
{
    void *ctx = p->alloc_ctx;
    size_t i, f;
    memset(w, 0, sizeof(*w));
    w->ctx = ctx;
    w->nl = p->line_count; w->nv = p->vertex_count; w->nh = p->halfedge_count;
    w->L = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, 3 * sizeof(double)));
    w->L0 = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, 3 * sizeof(double)));
    w->M = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, 6 * sizeof(double)));
    w->D = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, 3 * sizeof(double)));
    w->G = PSIMP__CAST(double *, psimp__calloc_array(ctx, w->nl, 3 * sizeof(double)));
    w->step = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, sizeof(double)));
    w->mark = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, w->nl, 1));
    w->fixed = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, w->nl, 1));
    w->P = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nv, 2 * sizeof(double)));
    w->he = PSIMP__CAST(psimp__simplify_he *, psimp__alloc_array(ctx, w->nh, sizeof(psimp__simplify_he)));
    w->cur = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, sizeof(double)));
    w->mlist = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nl, sizeof(psimp_index)));
    w->clist = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nl, sizeof(psimp_index)));
    w->clist2 = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nl, sizeof(psimp_index)));
    w->vlist = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nv, sizeof(psimp_index)));
    w->lstamp = PSIMP__CAST(unsigned *, psimp__calloc_array(ctx, w->nl, sizeof(unsigned)));
    w->vstamp = PSIMP__CAST(unsigned *, psimp__calloc_array(ctx, w->nv, sizeof(unsigned)));
    w->lastcur = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl ? w->nl : 1, sizeof(double)));
    if (!w->L || !w->L0 || !w->M || !w->D || !w->G || !w->step || !w->mark || !w->fixed || !w->P || !w->he ||
        !w->cur || !w->mlist || !w->clist || !w->clist2 || !w->vlist || !w->lstamp || !w->vstamp || !w->lastcur)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < w->nl; ++i) w->lastcur[i] = 1.0;
    memset(w->mark, 0, w->nl);
    for (i = 0; i < w->nl; ++i) { w->cur[i] = 0.0; w->step[i] = 0.0; }
    for (i = 0; i < w->nl; ++i) {
        const psimp_partition_line *l = &p->lines[i];
        double n = l->segment_count > 0 ? (double)l->segment_count : 1.0;
        w->fixed[i] = (unsigned char)(l->is_boundary != 0);
        w->L[3 * i] = l->line.a; w->L[3 * i + 1] = l->line.b; w->L[3 * i + 2] = l->line.c;
        memcpy(w->M + 6 * i, l->fidelity, 6 * sizeof(double));
        w->M[6 * i] += 0.5 * n * pr->lmin2; /* eq. 3: l_min^2 / 2 per segment on the rotation part */
        w->M[6 * i + 3] += 0.5 * n * pr->lmin2;
        if (!(w->M[6 * i + 5] > 0.0)) w->M[6 * i + 5] = 1.0; /* a line without segments: unit metric */
    }
    memcpy(w->L0, w->L, w->nl * 3 * sizeof(double));
    for (i = 0; i < w->nv; ++i) { w->P[2 * i] = p->vertices[i].x; w->P[2 * i + 1] = p->vertices[i].y; }
    /* travel direction of each half-edge from the side of its face's centroid (convex faces) */
    for (f = 0; f < p->face_count; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        double cx = 0.0, cy = 0.0;
        size_t k;
        for (k = 0; k < fc->count; ++k) {
            cx += p->vertices[p->halfedges[fc->first + k].origin].x;
            cy += p->vertices[p->halfedges[fc->first + k].origin].y;
        }
        cx /= (double)fc->count; cy /= (double)fc->count;
        for (k = 0; k < fc->count; ++k) {
            const double *l = w->L + 3 * p->halfedges[fc->first + k].line;
            /* from the edge itself (valid input: positive length); on a zero-length edge, from
             * the side of the centroid: the left of direction (b, -a) is where a x + b y + c > 0 */
            size_t h = fc->first + k, hn = fc->first + (k + 1) % fc->count;
            const psimp_partition_vertex *o = &p->vertices[p->halfedges[h].origin];
            const psimp_partition_vertex *e = &p->vertices[p->halfedges[hn].origin];
            double t = (e->x - o->x) * l[1] - (e->y - o->y) * l[0];
            if (t != 0.0) w->he[h].s = (signed char)(t > 0.0 ? 1 : -1);
            else w->he[h].s = (signed char)(l[0] * cx + l[1] * cy + l[2] > 0.0 ? 1 : -1);
        }
        for (k = 0; k < fc->count; ++k) {
            size_t h = fc->first + k, hp = fc->first + (k + fc->count - 1) % fc->count;
            psimp__simplify_he *e = &w->he[h];
            e->u = p->halfedges[h].origin; e->d = p->halfedges[fc->first + (k + 1) % fc->count].origin;
            e->li = p->halfedges[h].line; e->lp = p->halfedges[hp].line;
            e->sp = w->he[hp].s; e->pad = 0;
            e->first = (signed char)(p->halfedges[h].twin == PSIMP_NONE || p->halfedges[h].twin > h);
        }
    }
    if (energy_terms) {
        w->fidlim = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl ? w->nl : 1, sizeof(double)));
        w->far = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl ? w->nl : 1, 5 * sizeof(double)));
        w->cen = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl ? w->nl : 1, 2 * sizeof(double)));
        if (!w->fidlim || !w->far || !w->cen) return PSIMP_ERR_OUT_OF_MEMORY;
        for (i = 0; i < w->nl; ++i) {
            w->cen[2 * i] = w->M[6 * i + 2] / w->M[6 * i + 5];
            w->cen[2 * i + 1] = w->M[6 * i + 4] / w->M[6 * i + 5];
        }
        for (i = 0; i < w->nl; ++i) {
            const psimp_partition_line *ln = &p->lines[i];
            double d = psimp__simplify_farthest(p, w->L + 3 * i, i), ext = 0.0, s = p->frame.scale;
            size_t k;
            w->fidlim[i] = d > pr->epsilon ? d : pr->epsilon;
            for (k = 0; k < ln->segment_count; ++k) {
                const psimp_segment2 *g = &p->segments[p->line_segments[ln->segment_first + k]];
                double e = fabs(g->x0 - p->frame.cx), f;
                if ((f = fabs(g->y0 - p->frame.cy)) > e) e = f;
                if ((f = fabs(g->x1 - p->frame.cx)) > e) e = f;
                if ((f = fabs(g->y1 - p->frame.cy)) > e) e = f;
                if (e / s > ext) ext = e / s;
            }
            w->far[5 * i] = d;
            memcpy(w->far + 5 * i + 1, w->L + 3 * i, 3 * sizeof(double));
            w->far[5 * i + 4] = ext * (1.0 + 1e-12);
        }
    }
    return psimp__simplify_terms(p, w, energy_terms);
}

/* Fidelity of line i (eq. 2, 3); its derivative M L is written to D when not NULL. */
static inline double psimp__simplify_fid_term(const psimp__simplify_work *w, const double *L, size_t i, double *D)
{
    const double *m = w->M + 6 * i, *l = L + 3 * i;
    double q0 = m[0] * l[0] + m[1] * l[1] + m[2] * l[2];
    double q1 = m[1] * l[0] + m[3] * l[1] + m[4] * l[2];
    double q2 = m[2] * l[0] + m[4] * l[1] + m[5] * l[2];
    if (w->fixed[i]) { if (D) D[3 * i] = D[3 * i + 1] = D[3 * i + 2] = 0.0; return 0.0; } /* box lines never move */
    if (D) { D[3 * i] = q0; D[3 * i + 1] = q1; D[3 * i + 2] = q2; } /* d(1/2 L^T M L) = M L */
    return 0.5 * (l[0] * q0 + l[1] * q1 + l[2] * q2);
}

/* lambda1 sign(det) times the derivative of det(L_i, L_j, L_k) of triplet k, added to D. */
static void psimp__simplify_tri_grad(const psimp__simplify_params *pr, const psimp__simplify_work *w,
                                     const double *L, size_t k, double det, double *D)
{
    const psimp_index *t = w->tri + 3 * k;
    const double *x = L + 3 * t[0], *y = L + 3 * t[1], *z = L + 3 * t[2];
    double s = det > 0.0 ? pr->lambda1 : -pr->lambda1;
    D[3 * t[0]] += s * (y[1] * z[2] - y[2] * z[1]);
    D[3 * t[0] + 1] += s * (y[2] * z[0] - y[0] * z[2]);
    D[3 * t[0] + 2] += s * (y[0] * z[1] - y[1] * z[0]);
    D[3 * t[1]] += s * (z[1] * x[2] - z[2] * x[1]);
    D[3 * t[1] + 1] += s * (z[2] * x[0] - z[0] * x[2]);
    D[3 * t[1] + 2] += s * (z[0] * x[1] - z[1] * x[0]);
    D[3 * t[2]] += s * (x[1] * y[2] - x[2] * y[1]);
    D[3 * t[2] + 1] += s * (x[2] * y[0] - x[0] * y[2]);
    D[3 * t[2] + 2] += s * (x[0] * y[1] - x[1] * y[0]);
}

/* min(epsilon, |det|) of triplet k (eq. 6); lambda1 times its sub-gradient is added to D. The
 * determinant inline, the gradient apart: most triplets are clamped (no gradient). */
static inline double psimp__simplify_tri_term(const psimp__simplify_params *pr, const psimp__simplify_work *w,
                                              const double *L, size_t k, double *D)
{
    const psimp_index *t = w->tri + 3 * k;
    const double *x = L + 3 * t[0], *y = L + 3 * t[1], *z = L + 3 * t[2];
    double det = (x[1] * y[2] - x[2] * y[1]) * z[0] + (x[2] * y[0] - x[0] * y[2]) * z[1] + (x[0] * y[1] - x[1] * y[0]) * z[2];
    if (!(fabs(det) < pr->epsilon)) return pr->epsilon;
    if (D && det != 0.0) psimp__simplify_tri_grad(pr, w, L, k, det, D);
    return fabs(det);
}

/* min(sin alpha_max, |dot2d|) of pair k (eq. 7); lambda2 times its sub-gradient is added to D. */
static inline double psimp__simplify_pair_term(const psimp__simplify_params *pr, const psimp__simplify_work *w,
                                               const double *L, size_t k, double *D)
{
    psimp_index a = w->pair[2 * k], b = w->pair[2 * k + 1];
    const double *x = L + 3 * a, *y = L + 3 * b;
    double d = x[0] * y[0] + x[1] * y[1], s;
    if (!(fabs(d) < pr->sin_amax)) return pr->sin_amax;
    if (!D || d == 0.0) return fabs(d);
    s = d > 0.0 ? pr->lambda2 : -pr->lambda2;
    D[3 * a] += s * y[0];
    D[3 * a + 1] += s * y[1];
    D[3 * b] += s * x[0];
    D[3 * b + 1] += s * x[1];
    return fabs(d);
}

/* E (normalized frame) of lines L with metrics M; D (3 per line) receives dE/dL when not NULL. */
static double psimp__simplify_eval(const psimp__simplify_params *pr, const psimp__simplify_work *w,
                                   const double *L, double *D)
{
    double e_fid = 0.0, e_con = 0.0, e_ort = 0.0;
    size_t i;
    for (i = 0; i < w->nl; ++i) e_fid += psimp__simplify_fid_term(w, L, i, D);
    for (i = 0; i < w->ntri; ++i) e_con += psimp__simplify_tri_term(pr, w, L, i, D);
    for (i = 0; i < w->npair; ++i) e_ort += psimp__simplify_pair_term(pr, w, L, i, D);
    return e_fid + pr->lambda1 * e_con + pr->lambda2 * e_ort;
}

/* D of the active lines only (w->act): their fidelity and every term with one of them in it. The
 * D of the other lines is left stale; nothing reads it. */
static void psimp__simplify_eval_active(const psimp__simplify_params *pr, psimp__simplify_work *w)
{
    size_t k;
    for (k = 0; k < w->nact; ++k) (void)psimp__simplify_fid_term(w, w->L, w->act[k], w->D);
    for (k = 0; k < w->nact_tri; ++k) (void)psimp__simplify_tri_term(pr, w, w->L, w->act_tri[k], w->D);
    for (k = 0; k < w->nact_pair; ++k) (void)psimp__simplify_pair_term(pr, w, w->L, w->act_pair[k], w->D);
}

PSIMP_API psimp_result psimp_simplify_energy(const psimp_partition *p, const psimp_simplify_options *opt,
                                             double *out_energy, double *out_derivative)
{
    psimp__simplify_params pr;
    psimp__simplify_work w;
    psimp_result r;
    double e;
    if (!p || (p->line_count && !p->lines)) return PSIMP_ERR_INVALID_ARGUMENT;
    if ((r = psimp__simplify_params_make(opt, p, &pr)) != PSIMP_OK) return r;
    r = psimp__simplify_work_init(p, &pr, &w, 1);
    if (r == PSIMP_OK) {
        e = psimp__simplify_eval(&pr, &w, w.L, w.D);
        if (out_energy) *out_energy = e;
        if (out_derivative) memcpy(out_derivative, w.D, w.nl * 3 * sizeof(double));
    }
    psimp__simplify_work_free(&w);
    return r;
}

/* ---- guarded descent (eq. 12, Algorithm 1 inner loop) --------------------- */

static void psimp__simplify_mark(psimp__simplify_work *w, psimp_index l)
{
    if (w->mark[l]) return;
    w->mark[l] = 1;
    w->mlist[w->nm++] = l;
}

static void psimp__simplify_mark_vertex(const psimp_partition *p, psimp__simplify_work *w, psimp_index v)
{
    psimp__simplify_mark(w, p->vertices[v].line0);
    psimp__simplify_mark(w, p->vertices[v].line1);
}

/* Position of v from its defining lines, and the corners there when they are all between those
 * two lines (vsig +-1). Returns 0 with the lines marked when the point is at infinity or far out
 * (P is then left as it was) or a corner there turned reflex. */
static inline int psimp__simplify_vertex_pos(const psimp_partition *p, psimp__simplify_work *w, size_t v)
{
    const double *x = w->L + 3 * p->vertices[v].line0, *y = w->L + 3 * p->vertices[v].line1;
    double hx = x[1] * y[2] - x[2] * y[1], hy = x[2] * y[0] - x[0] * y[2], hw = x[0] * y[1] - x[1] * y[0];
    double iw = 1.0 / hw, px = hx * iw, py = hy * iw;
    int sg = w->vsig[v];
    /* one test for all: hw = 0 or an overflow gives an infinite or NaN square, and NaN fails it */
    if (!(px * px + py * py <= 4.0)) {
        psimp__simplify_mark_vertex(p, w, (psimp_index)v);
        return 0;
    }
    w->P[2 * v] = px;
    w->P[2 * v + 1] = py;
    if ((sg == 1 || sg == -1) && !((double)sg * hw >= -1e-12)) {
        psimp__simplify_mark_vertex(p, w, (psimp_index)v);
        return 0;
    }
    return 1;
}

/* Extra lines of v must pass through it (fused points stay fused). Inline, as most vertices have
 * only their two lines. */
static inline size_t psimp__simplify_check_extra(const psimp_partition *p, psimp__simplify_work *w, size_t v)
{
    size_t a, bad = 0;
    if (w->vl_first[v + 1] - w->vl_first[v] <= 2) return 0;
    for (a = w->vl_first[v]; a < w->vl_first[v + 1]; ++a) {
        psimp_index m = w->vl[a];
        const double *l = w->L + 3 * m;
        if (m == p->vertices[v].line0 || m == p->vertices[v].line1) continue;
        if (!(fabs(l[0] * w->P[2 * v] + l[1] * w->P[2 * v + 1] + l[2]) <= PSIMP__SIMPLIFY_CONCURRENT)) {
            psimp__simplify_mark(w, m);
            psimp__simplify_mark_vertex(p, w, (psimp_index)v);
            ++bad;
        }
    }
    return bad;
}

/* Marks the lines of half-edge h found invalid by psimp__simplify_check_len or _corner (the rare
 * path). */
static size_t psimp__simplify_mark_edge(const psimp_partition *p, psimp__simplify_work *w, size_t h, int inverted,
                                        int reflex)
{
    const psimp__simplify_he *e = &w->he[h];
    if (inverted) {
        psimp__simplify_mark(w, e->li);
        psimp__simplify_mark_vertex(p, w, e->u);
        psimp__simplify_mark_vertex(p, w, e->d);
    }
    if (reflex) {
        psimp__simplify_mark(w, e->li);
        psimp__simplify_mark(w, e->lp);
        psimp__simplify_mark_vertex(p, w, e->u);
    }
    return (size_t)(inverted + reflex);
}

/* Half-edge h (and so its twin) not inverted by more than d_p. Inline: the guard's inner loop. */
static inline size_t psimp__simplify_check_len(const psimp_partition *p, psimp__simplify_work *w, size_t h, double d_p)
{
    const psimp__simplify_he *e = &w->he[h];
    const double *l = w->L + 3 * e->li, *pu = w->P + 2 * e->u, *pd = w->P + 2 * e->d;
    double len = (double)e->s * ((pd[0] - pu[0]) * l[1] - (pd[1] - pu[1]) * l[0]);
    return len >= -d_p ? 0 : psimp__simplify_mark_edge(p, w, h, 1, 0);
}

/* The corner at the origin of half-edge h turns left (the directions (b, -a) of the incoming and
 * outgoing edges); flat corners (one line) always do. */
static inline size_t psimp__simplify_check_corner(const psimp_partition *p, psimp__simplify_work *w, size_t h)
{
    const psimp__simplify_he *e = &w->he[h];
    const double *l = w->L + 3 * e->li, *q = w->L + 3 * e->lp;
    double cr = (double)e->sp * (double)e->s * (q[0] * l[1] - q[1] * l[0]);
    return e->li == e->lp || cr >= -1e-12 ? 0 : psimp__simplify_mark_edge(p, w, h, 0, 1);
}

/* A line may not leave its input segments by more than its limit (epsilon, or where it was at
 * the start of the round if farther): refits through fused points can drag a line far from
 * its data (a line through two fused points close together turns with them), and the descent
 * alone does not see that cost. The line and the lines defining its fused points are marked. */
static size_t psimp__simplify_measure_fidelity(const psimp_partition *p, psimp__simplify_work *w, size_t i)
{
    size_t a;
    const double *l = w->L + 3 * i;
    double *f = w->far + 5 * i, d = psimp__simplify_farthest(p, l, i);
    f[0] = d;
    memcpy(f + 1, l, 3 * sizeof(double));
    if (d <= w->fidlim[i]) return 0;
    psimp__simplify_mark(w, (psimp_index)i);
    for (a = w->xl_first[i]; a < w->xl_first[i + 1]; ++a) psimp__simplify_mark_vertex(p, w, w->xl[a]);
    return 1;
}

/* The bound first, inline (most steps need no new measure): a segment end (x, y) moves off the
 * line by at most |da| |x| + |db| |y| + |dc| since the line was last measured (1e-15: rounding). */
static inline size_t psimp__simplify_check_fidelity(const psimp_partition *p, psimp__simplify_work *w, size_t i)
{
    const double *l = w->L + 3 * i, *f;
    if (!w->fidlim || w->fixed[i]) return 0;
    f = w->far + 5 * i; /* allocated with fidlim */
    if (f[0] + (fabs(l[0] - f[1]) + fabs(l[1] - f[2])) * f[4] + fabs(l[2] - f[3]) + 1e-15 <= w->fidlim[i]) return 0;
    return psimp__simplify_measure_fidelity(p, w, i);
}

/* Recomputes vertex positions from their defining lines and marks the lines of every element
 * that is no longer valid: an edge inverted by more than d_p, a reflex corner, a vertex at
 * infinity, a fused point off one of its lines. Returns the number of such elements. O(n). */
static size_t psimp__simplify_guard(const psimp_partition *p, psimp__simplify_work *w, double d_p)
{
    size_t v, h, bad = 0;
    for (v = 0; v < w->nv; ++v) bad += (size_t)!psimp__simplify_vertex_pos(p, w, v);
    for (v = 0; v < w->nxv; ++v) bad += psimp__simplify_check_extra(p, w, w->xv[v]);
    for (h = 0; h < w->nelen; ++h) bad += psimp__simplify_check_len(p, w, w->elen[h], d_p);
    for (h = 0; h < w->ncorner; ++h) bad += psimp__simplify_check_corner(p, w, w->corner[h]);
    for (v = 0; v < w->nl; ++v) bad += psimp__simplify_check_fidelity(p, w, v);
    return bad;
}

/* The same, only around the lines lines[0 .. n): the vertices on them (defined or extra), the
 * half-edges at those vertices and their corners. Cost: the size of that neighbourhood. */
static size_t psimp__simplify_guard_local(const psimp_partition *p, psimp__simplify_work *w, double d_p,
                                          const psimp_index *lines, size_t n)
{
    size_t k, a, nvx = 0, bad = 0;
    if (++w->stamp == 0) { memset(w->vstamp, 0, w->nv * sizeof(unsigned)); w->stamp = 1; }
    for (k = 0; k < n; ++k) {
        psimp_index l = lines[k];
        for (a = w->ld_first[l]; a < w->ld_first[l + 1]; ++a)
            if (w->vstamp[w->ld[a]] != w->stamp) { w->vstamp[w->ld[a]] = w->stamp; w->vlist[nvx++] = w->ld[a]; }
        for (a = w->xl_first[l]; a < w->xl_first[l + 1]; ++a)
            if (w->vstamp[w->xl[a]] != w->stamp) { w->vstamp[w->xl[a]] = w->stamp; w->vlist[nvx++] = w->xl[a]; }
    }
    for (k = 0; k < nvx; ++k) bad += (size_t)!psimp__simplify_vertex_pos(p, w, w->vlist[k]);
    for (k = 0; k < n; ++k) bad += psimp__simplify_check_fidelity(p, w, lines[k]);
    for (k = 0; k < nvx; ++k) {
        psimp_index v = w->vlist[k];
        int corners = w->vsig[v] == 2;
        bad += psimp__simplify_check_extra(p, w, v);
        for (a = w->vh_first[v]; a < w->vh_first[v + 1]; ++a) {
            psimp_index h = w->vh[a];
            const psimp__simplify_he *e = &w->he[h];
            if (e->u != v) { /* a box side ending here: from its origin when that is listed */
                if (w->vstamp[e->u] != w->stamp) bad += psimp__simplify_check_len(p, w, h, d_p);
                continue;
            }
            if (corners) bad += psimp__simplify_check_corner(p, w, h);
            /* each edge once: from the origin of its first half-edge when that is listed */
            if (e->first || w->vstamp[e->d] != w->stamp) bad += psimp__simplify_check_len(p, w, h, d_p);
        }
    }
    return bad;
}

/* The same, around the active lines of a local round (w->act): the region activate listed. */
static size_t psimp__simplify_guard_region(const psimp_partition *p, psimp__simplify_work *w, double d_p)
{
    size_t k, bad = 0;
    for (k = 0; k < w->nreg_v; ++k) bad += (size_t)!psimp__simplify_vertex_pos(p, w, w->reg_v[k]);
    for (k = 0; k < w->nact; ++k) bad += psimp__simplify_check_fidelity(p, w, w->act[k]);
    for (k = 0; k < w->nreg_xv; ++k) bad += psimp__simplify_check_extra(p, w, w->reg_xv[k]);
    for (k = 0; k < w->nreg_len; ++k) bad += psimp__simplify_check_len(p, w, w->reg_len[k], d_p);
    for (k = 0; k < w->nreg_corner; ++k) bad += psimp__simplify_check_corner(p, w, w->reg_corner[k]);
    return bad;
}

/* Vertex v where its defining lines meet (kept where they are parallel or the point is not finite). */
static inline void psimp__simplify_position(const psimp_partition *p, psimp__simplify_work *w, size_t v)
{
    const double *x = w->L + 3 * p->vertices[v].line0, *y = w->L + 3 * p->vertices[v].line1;
    double hw = x[0] * y[1] - x[1] * y[0], iw = 1.0 / hw;
    double px = (x[1] * y[2] - x[2] * y[1]) * iw, py = (x[2] * y[0] - x[0] * y[2]) * iw;
    if (hw == 0.0 || !psimp__isfinite(px) || !psimp__isfinite(py)) return;
    w->P[2 * v] = px;
    w->P[2 * v + 1] = py;
}

static void psimp__simplify_positions(const psimp_partition *p, psimp__simplify_work *w)
{
    size_t v;
    for (v = 0; v < w->nv; ++v) psimp__simplify_position(p, w, v);
}

/* Refits line i through the vertices where it is an extra line (translated through one, the line
 * through two, the orthogonal regression line through more), keeping its orientation. */
static void psimp__simplify_refit(psimp__simplify_work *w, size_t i)
{
    size_t a, n = w->xl_first[i + 1] - w->xl_first[i];
    double *l = w->L + 3 * i, cx = 0.0, cy = 0.0, sxx = 0.0, sxy = 0.0, syy = 0.0, na, nb, nn;
    for (a = w->xl_first[i]; a < w->xl_first[i + 1]; ++a) { cx += w->P[2 * w->xl[a]]; cy += w->P[2 * w->xl[a] + 1]; }
    cx /= (double)n; cy /= (double)n;
    for (a = w->xl_first[i]; a < w->xl_first[i + 1]; ++a) {
        double dx = w->P[2 * w->xl[a]] - cx, dy = w->P[2 * w->xl[a] + 1] - cy;
        sxx += dx * dx; sxy += dx * dy; syy += dy * dy;
    }
    na = l[0]; nb = l[1];
    if (n >= 2 && sxx + syy > 1e-12 && !(w->fixdir && w->fixdir[i])) {
        /* normal = eigenvector of the smaller eigenvalue of the scatter matrix */
        double t = 0.5 * atan2(2.0 * sxy, sxx - syy);
        double ux = cos(t), uy = sin(t);     /* principal direction */
        na = -uy; nb = ux;
        if (na * l[0] + nb * l[1] < 0.0) { na = -na; nb = -nb; }
    }
    nn = sqrt(na * na + nb * nb);
    l[0] = na / nn; l[1] = nb / nn;
    l[2] = -(l[0] * cx + l[1] * cy);
}

/* Line i is refitted through its fused points in a step: it has some, moves, and is no box line. */
static inline int psimp__simplify_refits(const psimp__simplify_work *w, size_t i)
{
    return w->xl_first[i + 1] > w->xl_first[i] && !w->fixed[i] && w->step[i] > 0.0 && w->cur[i] > 0.0;
}

/* Keeps fused points fused during the descent: every line that is an extra line of some vertices
 * is refitted through them, twice (the points move with the refits of their own lines). Only the
 * refits' inputs are brought up to date here, the fused points where their lines meet; the second
 * pass refits only the lines through a point that the first pass moved (elsewhere it would give
 * back what it was given). Every caller then recomputes the positions it needs (the guard: all
 * around the moved lines) and checks what is left. */
static void psimp__simplify_project(const psimp_partition *p, psimp__simplify_work *w)
{
    size_t i, k, a, n = w->nxlist;
    for (k = 0; k < n; ++k) {
        i = w->xlist[k];
        if (!psimp__simplify_refits(w, i)) continue;
        for (a = w->xl_first[i]; a < w->xl_first[i + 1]; ++a) psimp__simplify_position(p, w, w->xl[a]);
    }
    if (++w->stamp == 0) { memset(w->vstamp, 0, w->nv * sizeof(unsigned)); w->stamp = 1; }
    for (k = 0; k < n; ++k) {
        i = w->xlist[k];
        if (!psimp__simplify_refits(w, i)) continue;
        psimp__simplify_refit(w, i);
        for (a = w->ld_first[i]; a < w->ld_first[i + 1]; ++a) w->vstamp[w->ld[a]] = w->stamp;
    }
    for (k = 0; k < n; ++k) {
        i = w->xlist[k];
        if (!psimp__simplify_refits(w, i)) continue;
        for (a = w->xl_first[i]; a < w->xl_first[i + 1]; ++a)
            if (w->vstamp[w->xl[a]] == w->stamp) psimp__simplify_position(p, w, w->xl[a]);
    }
    for (k = 0; k < n; ++k) {
        int moved = 0;
        i = w->xlist[k];
        if (!psimp__simplify_refits(w, i)) continue;
        for (a = w->xl_first[i]; a < w->xl_first[i + 1] && !moved; ++a) moved = w->vstamp[w->xl[a]] == w->stamp;
        if (moved) psimp__simplify_refit(w, i);
    }
}

/* Right angles already there stay: the lines of every pair that meets at a vertex within 1e-4
 * degrees of 90 (the orthogonal_pairs test; box lines left out) only translate (w->fixdir).
 * Beyond the paper: the guarded descent holds some lines still at times, and a right angle whose
 * other line turned on meanwhile was lost for good. With `carried`, the flags are bit 2 of it
 * instead (the input's right angles, carried through the rebuilds): right angles the descent
 * makes along the way are not frozen, as two groups squared apart would then stay apart. */
static psimp_result psimp__simplify_fix_directions(const psimp_partition *p, psimp__simplify_work *w,
                                                   const unsigned char *carried)
{
    size_t k;
    const double tol = sin(1e-4 * 3.14159265358979323846 / 180.0);
    w->fixdir = PSIMP__CAST(unsigned char *, psimp__calloc_array(w->ctx, w->nl ? w->nl : 1, 1));
    if (!w->fixdir) return PSIMP_ERR_OUT_OF_MEMORY;
    if (carried) {
        for (k = 0; k < w->nl; ++k) w->fixdir[k] = (unsigned char)((carried[k] & 2) != 0 && !p->lines[k].is_boundary);
        return PSIMP_OK;
    }
    for (k = 0; k < w->npair; ++k) {
        psimp_index a = w->pair[2 * k], b = w->pair[2 * k + 1];
        if (p->lines[a].is_boundary || p->lines[b].is_boundary) continue;
        if (fabs(w->L[3 * a] * w->L[3 * b] + w->L[3 * a + 1] * w->L[3 * b + 1]) <= tol) w->fixdir[a] = w->fixdir[b] = 1;
    }
    return PSIMP_OK;
}

/* Beyond the paper: after the first round, a round descends only near the last reductions. The
 * lines of merged elements (bit 3 of hold, set by the reductions and carried through the rebuild
 * like the other bits) and PSIMP__SIMPLIFY_RINGS rings of lines around them (lines sharing a
 * vertex) are active; the others keep still as if held. Elsewhere the terms are the ones the last
 * whole descent already settled: descending there again only shuffles lines about the same
 * minimum (measured: most lines moved by 1e-4 to 1e-2 per round without a reduction following),
 * so the rounds after the first cost what changed, not the size of the city. Clears bit 3. */
static psimp_result psimp__simplify_activate(const psimp_partition *p, psimp__simplify_work *w, unsigned char *hold)
{
    unsigned char *on;
    size_t i, v, a, k;
    int ring;
    w->act = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, w->nl ? w->nl : 1, sizeof(psimp_index)));
    w->act_tri = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, w->ntri ? w->ntri : 1, sizeof(psimp_index)));
    w->act_pair = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, w->npair ? w->npair : 1, sizeof(psimp_index)));
    on = PSIMP__CAST(unsigned char *, psimp__calloc_array(w->ctx, w->nl ? w->nl : 1, 1));
    if (!w->act || !w->act_tri || !w->act_pair || !on) {
        psimp__free(w->ctx, on, w->nl ? w->nl : 1);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < w->nl; ++i) on[i] = (unsigned char)((hold[i] & 4) != 0);
    for (ring = 0; ring < PSIMP__SIMPLIFY_RINGS; ++ring) {
        for (v = 0; v < w->nv; ++v) {
            int any = 0;
            for (a = w->vl_first[v]; a < w->vl_first[v + 1] && !any; ++a) any = on[w->vl[a]] == 1;
            if (any)
                for (a = w->vl_first[v]; a < w->vl_first[v + 1]; ++a) if (!on[w->vl[a]]) on[w->vl[a]] = 2;
        }
        for (i = 0; i < w->nl; ++i) if (on[i]) on[i] = 1;
    }
    w->nact = w->nact_tri = w->nact_pair = 0;
    for (i = 0; i < w->nl; ++i) {
        hold[i] = (unsigned char)(hold[i] & ~4);
        if (on[i] && !p->lines[i].is_boundary && !(hold[i] & 1)) w->act[w->nact++] = (psimp_index)i;
        else on[i] = 0;
    }
    for (k = 0, w->nxlist = 0; k < w->nact; ++k) /* the refits: active lines only */
        if (w->xl_first[w->act[k] + 1] > w->xl_first[w->act[k]]) w->xlist[w->nxlist++] = w->act[k];
    for (k = 0; k < w->ntri; ++k)
        if (on[w->tri[3 * k]] || on[w->tri[3 * k + 1]] || on[w->tri[3 * k + 2]]) w->act_tri[w->nact_tri++] = (psimp_index)k;
    for (k = 0; k < w->npair; ++k)
        if (on[w->pair[2 * k]] || on[w->pair[2 * k + 1]]) w->act_pair[w->nact_pair++] = (psimp_index)k;
    psimp__free(w->ctx, on, w->nl ? w->nl : 1);
    /* the guard's region: the vertices on active lines (defined or extra), every edge with an end
     * among them, the listed corners there (what psimp__simplify_guard_local finds each time) */
    w->reg_v = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, w->nv ? w->nv : 1, sizeof(psimp_index)));
    w->reg_len = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, w->nh ? w->nh : 1, sizeof(psimp_index)));
    w->reg_corner = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, w->nh ? w->nh : 1, sizeof(psimp_index)));
    w->reg_xv = PSIMP__CAST(psimp_index *, psimp__alloc_array(w->ctx, w->nv ? w->nv : 1, sizeof(psimp_index)));
    on = PSIMP__CAST(unsigned char *, psimp__calloc_array(w->ctx, w->nv ? w->nv : 1, 1));
    if (!w->reg_v || !w->reg_len || !w->reg_corner || !w->reg_xv || !on) {
        psimp__free(w->ctx, on, w->nv ? w->nv : 1);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (k = 0; k < w->nact; ++k) {
        psimp_index l = w->act[k];
        for (a = w->ld_first[l]; a < w->ld_first[l + 1]; ++a) on[w->ld[a]] = 1;
        for (a = w->xl_first[l]; a < w->xl_first[l + 1]; ++a) on[w->xl[a]] = 1;
    }
    w->nreg_v = w->nreg_len = w->nreg_corner = w->nreg_xv = 0;
    for (v = 0; v < w->nv; ++v) if (on[v]) w->reg_v[w->nreg_v++] = (psimp_index)v;
    for (k = 0; k < w->nxv; ++k) if (on[w->xv[k]]) w->reg_xv[w->nreg_xv++] = w->xv[k];
    for (k = 0; k < w->nelen; ++k) {
        const psimp__simplify_he *e = &w->he[w->elen[k]];
        if (on[e->u] || on[e->d]) w->reg_len[w->nreg_len++] = w->elen[k];
    }
    for (k = 0; k < w->ncorner; ++k)
        if (on[w->he[w->corner[k]].u]) w->reg_corner[w->nreg_corner++] = w->corner[k];
    psimp__free(w->ctx, on, w->nv ? w->nv : 1);
    return PSIMP_OK;
}

/* Line i at fraction cur[i] of its step from L0. */
static inline void psimp__simplify_apply(psimp__simplify_work *w, size_t i)
{
    if (w->step[i] > 0.0 && w->cur[i] > 0.0 &&
        psimp__simplify_update(w->L0 + 3 * i, w->G + 3 * i, w->step[i] * w->cur[i], w->L + 3 * i))
        return;
    memcpy(w->L + 3 * i, w->L0 + 3 * i, 3 * sizeof(double));
}

/* Local projection after lines list[0 .. *n) moved: the vertices they define are recomputed and
 * the extra lines through those vertices refitted; refitted lines join the list. */
static void psimp__simplify_project_local(const psimp_partition *p, psimp__simplify_work *w, psimp_index *list,
                                          size_t *n)
{
    size_t k, a, b, n0 = *n;
    for (k = 0; k < n0; ++k) {
        psimp_index l = list[k];
        for (a = w->ld_first[l]; a < w->ld_first[l + 1]; ++a) psimp__simplify_position(p, w, w->ld[a]);
    }
    for (k = 0; k < n0; ++k) /* a line through fused points stays through them */
        if (psimp__simplify_refits(w, list[k])) psimp__simplify_refit(w, list[k]);
    for (k = 0; k < n0; ++k) {
        psimp_index l = list[k];
        for (a = w->ld_first[l]; a < w->ld_first[l + 1]; ++a) {
            psimp_index v = w->ld[a];
            if (w->vl_first[v + 1] - w->vl_first[v] <= 2) continue; /* no extra line (as check_extra) */
            for (b = w->vl_first[v]; b < w->vl_first[v + 1]; ++b) {
                psimp_index m = w->vl[b];
                if (m == p->vertices[v].line0 || m == p->vertices[v].line1) continue;
                if (w->fixed[m] || !(w->step[m] > 0.0) || !(w->cur[m] > 0.0)) continue;
                psimp__simplify_apply(w, m);
                psimp__simplify_refit(w, m);
                if (w->lstamp[m] != w->stamp) { w->lstamp[m] = w->stamp; list[(*n)++] = m; }
            }
        }
    }
}

/* After a check marked lines: each marked line that moved (cur > 0) halves its move while the
 * fraction left is above `retry`, else goes back to L0 (retry >= 1: back at once); the lines
 * that went back and their neighbourhoods are checked again, locally, until nothing new is
 * marked. Returns the number of lines sent back to L0. */
static size_t psimp__simplify_settle(const psimp_partition *p, const psimp__simplify_params *pr,
                                     psimp__simplify_work *w, double retry)
{
    size_t i, k, n2, back = 0;
    int pass;
    for (pass = 0; pass < 256 && w->nm > 0; ++pass) {
        if (++w->stamp == 0) { memset(w->lstamp, 0, w->nl * sizeof(unsigned)); w->stamp = 1; }
        n2 = 0;
        for (k = 0; k < w->nm; ++k) {
            i = w->mlist[k];
            w->mark[i] = 0;
            if (!(w->cur[i] > 0.0)) continue; /* already still (or invalid before the move) */
            w->cur[i] = w->cur[i] > retry ? 0.5 * w->cur[i] : 0.0;
            if (w->cur[i] == 0.0) ++back;
            w->lstamp[i] = w->stamp; w->clist2[n2++] = (psimp_index)i;
        }
        w->nm = 0;
        if (n2 == 0) break;
        for (k = 0; k < n2; ++k) psimp__simplify_apply(w, w->clist2[k]);
        psimp__simplify_project_local(p, w, w->clist2, &n2);
        psimp__simplify_guard_local(p, w, pr->fuse_p, w->clist2, n2);
    }
    for (k = 0; k < w->nm; ++k) w->mark[w->mlist[k]] = 0;
    w->nm = 0;
    return back;
}

/* One gradient step at alpha. Every line takes its whole step (one O(n) check), or half or a
 * quarter of it when the last step cut it short; the lines of invalid elements then halve it
 * down to a quarter and else take no step this time, the neighbourhoods of the lines that went
 * back checked again (locally) until nothing new is invalid. Few retries: alpha shrinks from
 * step to step anyway, so a line next to an edge that is collapsing closes in on it over the
 * next steps (six halvings and a global recheck per step cost most of the time on large
 * scenes). Measured, starting blocked lines lower (160-building bench scene): 3.97 s to 3.25 s,
 * 1,817 polygons out to 1,806; over 15 L + U buildings x 5 lambda1, runs left with 25 lines or
 * more went from 15 of 75 to 5. A line whose last try took nothing tries only every other step
 * (most halvings were lines next to a closed edge failing at every step): measured over four
 * 160-building bench scenes, 15% less time for 6,752 polygons out against 6,808. Returns the
 * number of lines left with no step; *frozen counts the same. */
static size_t psimp__simplify_step(const psimp_partition *p, const psimp__simplify_params *pr,
                                   psimp__simplify_work *w, double alpha, size_t *frozen)
{
    size_t i, k, n = w->act ? w->nact : w->nl;
    if (w->act) { /* only the active lines move: the others keep L0 = L and no step */
        psimp__simplify_eval_active(pr, w);
        for (k = 0; k < n; ++k) memcpy(w->L0 + 3 * w->act[k], w->L + 3 * w->act[k], 3 * sizeof(double));
    } else {
        psimp__simplify_eval(pr, w, w->L, w->D);
        memcpy(w->L0, w->L, w->nl * 3 * sizeof(double));
    }
    for (k = 0; k < n; ++k) {
        const double *m, *g;
        double rot, mov, x, y, s = alpha;
        i = w->act ? w->act[k] : k;
        m = w->M + 6 * i; g = w->G + 3 * i;
        w->step[i] = 0.0;
        w->cur[i] = 0.0;
        if (w->fixed[i] || (w->hold && (w->hold[i] & 1))) continue;
        if (w->lastcur[i] == 0.0 && (w->tick & 1u)) { w->cur[i] = -1.0; continue; } /* resting: L stays L0 */
        if (w->fixdir && w->fixdir[i]) { /* translation only: the metric of c is m22 */
            w->G[3 * i] = 0.0; w->G[3 * i + 1] = 0.0; w->G[3 * i + 2] = w->D[3 * i + 2] / m[5];
        } else {
            psimp__simplify_gradient(w->L0 + 3 * i, w->M + 6 * i, w->D + 3 * i, w->G + 3 * i);
        }
        /* trust region: a step turns a line by at most max_turn and moves the centre of its
         * segments by at most max_move, so large early steps cannot throw lines across the scene */
        x = w->cen[2 * i]; y = w->cen[2 * i + 1];
        rot = alpha * sqrt(g[0] * g[0] + g[1] * g[1]);
        mov = alpha * fabs(g[0] * x + g[1] * y + g[2]);
        if (rot > pr->max_turn) s *= pr->max_turn / rot;
        if (s / alpha * mov > pr->max_move) s *= pr->max_move / (s / alpha * mov);
        w->step[i] = s;
        /* a line cut short in the last step starts from twice what it took (a quarter if it took
         * nothing): next to an edge that has closed it would halve to nothing at every step */
        w->cur[i] = !(s > 0.0) ? 0.0 : w->lastcur[i] >= 0.5 ? 1.0 : w->lastcur[i] >= PSIMP__SIMPLIFY_RETRY ? 0.5
                                                                                       : PSIMP__SIMPLIFY_RETRY;
        psimp__simplify_apply(w, i);
    }
    w->nm = 0;
    psimp__simplify_project(p, w);
    /* around the active lines (the region activate listed); the whole guard when they are most
     * of them (early rounds): the same checks without the indirection */
    if (w->act && 10 * w->nact < 9 * w->nl) psimp__simplify_guard_region(p, w, pr->fuse_p);
    else psimp__simplify_guard(p, w, pr->fuse_p);
    /* half the step, then a quarter (a line next to a collapsing edge can still turn), then no
     * step */
    *frozen = psimp__simplify_settle(p, pr, w, PSIMP__SIMPLIFY_RETRY);
    for (k = 0; k < (w->act ? w->nact : w->nl); ++k) {
        i = w->act ? w->act[k] : k;
        if (w->cur[i] < 0.0) { w->cur[i] = 0.0; continue; }
        w->lastcur[i] = w->step[i] > 0.0 ? w->cur[i] : 1.0;
    }
    ++w->tick;
    return *frozen;
}

/* The inner loop of Algorithm 1: alpha_k = alpha0 r^k while alpha > alpha_min. (Stopping the
 * descent early when edges collapse, for their fusions, was tried: on large scenes some edge is
 * always collapsing, so the rounds multiplied and each fused little.) */
static void psimp__simplify_descend(const psimp_partition *p, const psimp__simplify_params *pr,
                                    psimp__simplify_work *w, psimp_simplify_stats *st)
{
    size_t frozen;
    double alpha;
    for (alpha = pr->alpha0; alpha > pr->alpha_min; alpha *= pr->r) {
        st->rejected_lines += psimp__simplify_step(p, pr, w, alpha, &frozen);
        st->gradient_steps++;
    }
}

/* ---- reductions: union-find decisions and their propagation (6.4) --------- */

typedef struct psimp__simplify_merge {
    void *ctx;
    size_t nl, nv;
    psimp_index *lpar, *vpar;   /* union-find parents over lines and vertices */
    double *Lrep;               /* coordinates of each root line */
    double *lw;                 /* weight (m22) of each root line */
    unsigned char *lb;          /* root line contains a box line */
    psimp_index *vl_first, *vl; /* root vertex -> root lines (last propagation pass) */
    size_t vl_cap;
    double *Q;                  /* position of each root vertex */
    unsigned char *qok;         /* root vertex has two lines or more */
    unsigned char *lockv, *lockl; /* elements that first decisions leave alone (caller's arrays) */
    unsigned char *lockc, *colm;  /* lines near-collinear merges leave alone; lines they merged */
    unsigned char *busy;          /* p's lines of this attempt's merges: bit 3 of their flags in q */
    int forced;                   /* propagation: merges required by the invariants ignore locks */
    const unsigned char *carry_l; /* flags on p's lines to map onto q (psimp__simplify_round), or NULL */
    unsigned char *carried_l;     /* what they become on q's lines (rebuild output) */
    unsigned char *lastv, *lastl; /* p's elements near the last rebuild's bad spots (caller's arrays) */
    /* propagation: roots that took part in a union since the last pass that scanned every key
     * (aff_l, aff_v), the lines those touch (tl), and whether such a pass has run (restricted) */
    unsigned char *aff_l, *aff_v, *tl;
    int restricted;
    size_t carried_nl;
    size_t line_merges, point_merges, removals;
} psimp__simplify_merge;

static void psimp__simplify_merge_free(psimp__simplify_merge *g)
{
    void *c = g->ctx;
    psimp__free(c, g->lpar, g->nl * sizeof(psimp_index));
    psimp__free(c, g->vpar, g->nv * sizeof(psimp_index));
    psimp__free(c, g->Lrep, g->nl * 3 * sizeof(double));
    psimp__free(c, g->lw, g->nl * sizeof(double));
    psimp__free(c, g->lb, g->nl);
    psimp__free(c, g->vl_first, (g->nv + 1) * sizeof(psimp_index));
    psimp__free(c, g->vl, g->vl_cap * sizeof(psimp_index));
    psimp__free(c, g->Q, g->nv * 2 * sizeof(double));
    psimp__free(c, g->qok, g->nv);
    psimp__free(c, g->aff_l, g->nl ? g->nl : 1);
    psimp__free(c, g->aff_v, g->nv ? g->nv : 1);
    psimp__free(c, g->tl, g->nl ? g->nl : 1);
    psimp__free(c, g->carried_l, g->carried_nl);
    memset(g, 0, sizeof(*g));
    g->ctx = c;
}

static psimp_index psimp__simplify_find(psimp_index *par, psimp_index x)
{
    while (par[x] != x) {
        par[x] = par[par[x]];
        x = par[x];
    }
    return x;
}

static int psimp__simplify_unite_lines(psimp__simplify_merge *g, psimp_index a, psimp_index b)
{
    psimp_index ra = psimp__simplify_find(g->lpar, a), rb = psimp__simplify_find(g->lpar, b), root, other, keep;
    if (ra == rb || (g->lb[ra] && g->lb[rb]) || (!g->forced && (g->lockl[ra] || g->lockl[rb]))) return 0;
    root = ra < rb ? ra : rb;
    other = ra < rb ? rb : ra;
    /* the merged line keeps the box line, else the heavier line, else the lower index */
    if (g->lb[ra] != g->lb[rb]) keep = g->lb[ra] ? ra : rb;
    else if (g->lw[ra] != g->lw[rb]) keep = g->lw[ra] > g->lw[rb] ? ra : rb;
    else keep = root;
    memmove(g->Lrep + 3 * root, g->Lrep + 3 * keep, 3 * sizeof(double));
    g->lw[root] = g->lw[ra] + g->lw[rb];
    g->lb[root] = (unsigned char)(g->lb[ra] | g->lb[rb]);
    g->lpar[other] = root;
    g->line_merges++;
    g->aff_l[root] = 1;
    return 1;
}

static int psimp__simplify_unite_vertices(psimp__simplify_merge *g, psimp_index a, psimp_index b)
{
    psimp_index ra = psimp__simplify_find(g->vpar, a), rb = psimp__simplify_find(g->vpar, b);
    if (ra == rb || (!g->forced && (g->lockv[ra] || g->lockv[rb]))) return 0;
    if (ra < rb) g->vpar[rb] = ra;
    else g->vpar[ra] = rb;
    g->point_merges++;
    g->aff_v[ra < rb ? ra : rb] = 1;
    return 1;
}

static psimp_result psimp__simplify_merge_init(const psimp_partition *p, const psimp__simplify_work *w,
                                               psimp__simplify_merge *g)
{
    size_t i;
    memset(g, 0, sizeof(*g));
    g->ctx = p->alloc_ctx;
    g->nl = p->line_count; g->nv = p->vertex_count;
    g->lpar = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->nl, sizeof(psimp_index)));
    g->vpar = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->nv, sizeof(psimp_index)));
    g->Lrep = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, g->nl, 3 * sizeof(double)));
    g->lw = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, g->nl, sizeof(double)));
    g->lb = PSIMP__CAST(unsigned char *, psimp__alloc_array(g->ctx, g->nl, 1));
    g->Q = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, g->nv, 2 * sizeof(double)));
    g->qok = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, g->nv, 1));
    g->aff_l = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, g->nl ? g->nl : 1, 1));
    g->aff_v = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, g->nv ? g->nv : 1, 1));
    g->tl = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, g->nl ? g->nl : 1, 1));
    if (!g->lpar || !g->vpar || !g->Lrep || !g->lw || !g->lb || !g->Q || !g->qok || !g->aff_l || !g->aff_v || !g->tl)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < g->nl; ++i) {
        g->lpar[i] = (psimp_index)i;
        g->lw[i] = w->M[6 * i + 5];
        g->lb[i] = (unsigned char)(p->lines[i].is_boundary != 0);
    }
    memcpy(g->Lrep, w->L, g->nl * 3 * sizeof(double));
    for (i = 0; i < g->nv; ++i) g->vpar[i] = (psimp_index)i;
    memcpy(g->Q, w->P, g->nv * 2 * sizeof(double));
    return PSIMP_OK;
}

/* 1 when line `keep` passes within PSIMP__SIMPLIFY_COLLINEAR_FUSED epsilon of every fused point
 * of line `other` (a vertex of three lines or more, or one at an edge shorter than fuse_p, whose
 * fusion is pending): merged onto `keep`, `other` moves, and its fused points move onto `keep`
 * with it, their other lines refitted through them by the rebuild. A point the kept line misses
 * by more would drag those lines too far, and the faces around it fold (measured, with no bound:
 * every bad spot of these merges); the rebuild's check still decides each merge. */
static int psimp__simplify_keeps_fused(const psimp_partition *p, const psimp__simplify_work *w,
                                       const psimp__simplify_params *pr, psimp_index keep, psimp_index other)
{
    const double *l = w->L + 3 * keep;
    double tol = PSIMP__SIMPLIFY_COLLINEAR_FUSED * pr->epsilon > pr->fuse_p ? PSIMP__SIMPLIFY_COLLINEAR_FUSED * pr->epsilon
                                                                             : pr->fuse_p;
    size_t a, b, pass;
    for (pass = 0; pass < 2; ++pass) {
        const psimp_index *first = pass ? w->xl_first : w->ld_first, *list = pass ? w->xl : w->ld;
        for (a = first[other]; a < first[other + 1]; ++a) {
            psimp_index v = list[a];
            int fused = w->vl_first[v + 1] - w->vl_first[v] >= 3;
            for (b = w->vh_first[v]; b < w->vh_first[v + 1] && !fused; ++b) {
                psimp_index h = w->vh[b], u = p->halfedges[h].origin, d = w->he[h].d;
                double dx = w->P[2 * d] - w->P[2 * u], dy = w->P[2 * d + 1] - w->P[2 * u + 1];
                fused = dx * dx + dy * dy < pr->fuse_p * pr->fuse_p;
            }
            if (fused && !(fabs(l[0] * w->P[2 * v] + l[1] * w->P[2 * v + 1] + l[2]) <= tol)) return 0;
        }
    }
    return 1;
}

/* 1 when moving line `other` onto `keep` slides none of its vertices past another vertex along
 * the line that crosses it there (a vertex on `keep` itself excepted: the moved one joins it).
 * Such a slide folds the faces between the two, and the rebuild is then invalid. Measured on the
 * 160-building bench scene: 61 rebuilds to 41, 2,884 polygons to 1,711 (was 1,806). */
static int psimp__simplify_slides_clear(const psimp_partition *p, const psimp__simplify_work *w,
                                        const psimp__simplify_params *pr, psimp_index keep, psimp_index other)
{
    const double *k = w->L + 3 * keep;
    size_t a, b, pass;
    for (a = w->ld_first[other]; a < w->ld_first[other + 1]; ++a) {
        psimp_index v = w->ld[a];
        psimp_index dl = p->vertices[v].line0 == other ? p->vertices[v].line1 : p->vertices[v].line0;
        const double *d = w->L + 3 * dl;
        double hw = k[0] * d[1] - k[1] * d[0], qx, qy, t0, t1;
        if (dl == keep) continue; /* the vertex where the two meet */
        if (!(fabs(hw) > 1e-12)) return 0;
        qx = (k[1] * d[2] - k[2] * d[1]) / hw;
        qy = (k[2] * d[0] - k[0] * d[2]) / hw;
        t0 = w->P[2 * v] * d[1] - w->P[2 * v + 1] * d[0];
        t1 = qx * d[1] - qy * d[0];
        if (t0 > t1) { double t = t0; t0 = t1; t1 = t; }
        for (pass = 0; pass < 2; ++pass) {
            const psimp_index *first = pass ? w->xl_first : w->ld_first, *list = pass ? w->xl : w->ld;
            for (b = first[dl]; b < first[dl + 1]; ++b) {
                psimp_index u = list[b];
                double t = w->P[2 * u] * d[1] - w->P[2 * u + 1] * d[0];
                if (u == v || !(t > t0 + pr->fuse_p && t < t1 - pr->fuse_p)) continue;
                if (!(fabs(k[0] * w->P[2 * u] + k[1] * w->P[2 * u + 1] + k[2]) <= pr->fuse_p)) return 0;
            }
        }
    }
    return 1;
}

/* Near-collinear line merges (beyond the paper), among the first decisions of every round and
 * alone in the end passes: two lines that meet at a vertex within alpha_max of parallel are one
 * line when every segment end of the one merged away lies within epsilon of the one kept (the
 * bound every line keeps to its segments). Measured, against epsilon / 2 and epsilon / 3, over 15
 * L + U buildings x 5 lambda1: mean lines out 21.65 (21.69, 21.77; 25.8 without these merges),
 * a larger lambda1 giving more lines 8 times in 60 (11, 16), 160-building bench scene 1,706
 * polygons out (1,711, 1,716). The kept line, whose coordinates the merged line takes, is a line of
 * the input's right angles if one of the two is (it only translates), else the heavier, else the
 * lighter when only that passes near the fused points of both (psimp__simplify_keeps_fused).
 * Why: with a strong lambda1 (2.5 on the L + U test building) edges close into fused points
 * before the pieces of a jittered wall can fuse, and the pieces, held through those points, stay
 * apart as slivers (29 lines where lambda1 = 1.2 gives 20). One merge per line per pass: a chain
 * of pieces fuses over successive rounds, each checked against the line that is kept. They stand
 * for what concurrency would do, so lambda1 = 0 turns them off (with both weights 0 nothing but
 * exact duplicates may merge). */
static void psimp__simplify_decide_collinear(const psimp_partition *p, const psimp__simplify_work *w,
                                             const psimp__simplify_params *pr, psimp__simplify_merge *g)
{
    const double sq = sin(1e-4 * 3.14159265358979323846 / 180.0);
    size_t a, b, v;
    int fi, fj;
    if (!(pr->lambda1 > 0.0)) return;
    for (v = 0; v < p->vertex_count; ++v)
        for (a = w->vl_first[v]; a < w->vl_first[v + 1]; ++a)
            for (b = a + 1; b < w->vl_first[v + 1]; ++b) {
                psimp_index i = w->vl[a], j = w->vl[b], keep, other;
                const double *li = w->L + 3 * i, *lj = w->L + 3 * j;
                if (p->lines[i].is_boundary || p->lines[j].is_boundary) continue;
                if (g->lockc && (g->lockc[i] || g->lockc[j])) continue;
                if (psimp__simplify_find(g->lpar, i) != i || psimp__simplify_find(g->lpar, j) != j) continue;
                if (g->lw[i] != w->M[6 * i + 5] || g->lw[j] != w->M[6 * j + 5]) continue; /* merged this pass */
                if (!(fabs(li[0] * lj[1] - li[1] * lj[0]) < pr->sin_amax)) continue;
                fi = w->fixdir && w->fixdir[i];
                fj = w->fixdir && w->fixdir[j];
                if (fi && fj && !(fabs(li[0] * lj[1] - li[1] * lj[0]) <= sq)) continue; /* two right angles */
                keep = g->lw[i] > g->lw[j] || (g->lw[i] == g->lw[j] && i < j) ? i : j;
                if (fi != fj) keep = fi ? i : j; /* the merged line only translates: its direction */
                other = keep == i ? j : i;
                /* the merged line takes the coordinates of the heavier line, or of the lighter
                 * one when only that passes near every fused point of both */
                if (!psimp__simplify_keeps_fused(p, w, pr, keep, other)) {
                    psimp_index t = keep;
                    if (fi != fj) continue;
                    keep = other; other = t;
                    if (!psimp__simplify_keeps_fused(p, w, pr, keep, other)) continue;
                }
                if (!(psimp__simplify_farthest(p, w->L + 3 * keep, other) <= pr->epsilon)) continue;
                if (!psimp__simplify_slides_clear(p, w, pr, keep, other)) continue;
                if (!psimp__simplify_unite_lines(g, i, j)) continue;
                memcpy(g->Lrep + 3 * psimp__simplify_find(g->lpar, i), w->L + 3 * keep, 3 * sizeof(double));
                if (g->colm) g->colm[i] = g->colm[j] = 1;
            }
}

/* First decisions of a round: the eta triplets of appendix A, and their conditions tested
 * directly on edges (shorter than d_p) and on lines meeting at a vertex (within d_l), then the
 * near-collinear merges; at the end pass (end_pass), only those. */
static void psimp__simplify_decide(const psimp_partition *p, const psimp__simplify_work *w,
                                   const psimp__simplify_params *pr, int end_pass, psimp__simplify_merge *g)
{
    size_t h, a, b, v;
    if (end_pass) { psimp__simplify_decide_collinear(p, w, pr, g); return; }
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_index i = p->halfedges[h].line, u = p->halfedges[h].origin, d = w->he[h].d;
        const double *li = w->L + 3 * i;
        double len = (double)w->he[h].s *
                     ((w->P[2 * d] - w->P[2 * u]) * li[1] - (w->P[2 * d + 1] - w->P[2 * u + 1]) * li[0]);
        if (p->halfedges[h].twin != PSIMP_NONE && p->halfedges[h].twin < h) continue;
        /* an edge of zero length (or inverted) must go, locked or not: it is invalid as is; a
         * short edge that is still positive is a decision like any other, so a merge group it
         * starts can be locked out when its rebuild is invalid */
        g->forced = len < PSIMP__SIMPLIFY_ZERO_EDGE;
        if (fabs(len) < pr->fuse_p) psimp__simplify_unite_vertices(g, u, d);
        g->forced = 0;
        for (a = w->vl_first[u]; a < w->vl_first[u + 1]; ++a)
            for (b = w->vl_first[d]; b < w->vl_first[d + 1]; ++b) {
                psimp_index j = w->vl[a], k = w->vl[b];
                psimp_line2 Li, Lj, Lk;
                int c;
                if (j == i || k == i || j == k) continue;
                Li = psimp__simplify_L(li); Lj = psimp__simplify_L(w->L + 3 * j); Lk = psimp__simplify_L(w->L + 3 * k);
                if (!(fabs(psimp_line2_det(Li, Lj, Lk)) < pr->eta)) continue;
                c = psimp_simplify_classify(Li, Lj, Lk, pr->fuse_p, pr->fuse_l, pr->radius);
                if (c == PSIMP_REDUCE_LINES_IJ) psimp__simplify_unite_lines(g, i, j);
                else if (c == PSIMP_REDUCE_LINES_IK) psimp__simplify_unite_lines(g, i, k);
                else if (c == PSIMP_REDUCE_LINES_JK) psimp__simplify_unite_lines(g, j, k);
                else if (c == PSIMP_REDUCE_POINTS && fabs(len) < pr->fuse_p) psimp__simplify_unite_vertices(g, u, d);
                else if (c == PSIMP_REDUCE_OUTSIDE) g->removals++;
            }
    }
    for (v = 0; v < p->vertex_count; ++v)
        for (a = w->vl_first[v]; a < w->vl_first[v + 1]; ++a)
            for (b = a + 1; b < w->vl_first[v + 1]; ++b)
                if (psimp__simplify_line_dist(w->L + 3 * w->vl[a], w->L + 3 * w->vl[b]) < pr->fuse_l)
                    psimp__simplify_unite_lines(g, w->vl[a], w->vl[b]);
    psimp__simplify_decide_collinear(p, w, pr, g);
}

typedef struct psimp__simplify_key { psimp_index a, b, v, pad; double t; } psimp__simplify_key;

static int psimp__simplify_cmp_key(const void *x, const void *y, void *ctx)
{
    const psimp__simplify_key *p = (const psimp__simplify_key *)x, *q = (const psimp__simplify_key *)y;
    (void)ctx;
    if (p->a != q->a) return p->a < q->a ? -1 : 1;
    if (p->b != q->b) return p->b < q->b ? -1 : 1;
    if (p->t != q->t) return p->t < q->t ? -1 : 1;
    if (p->v != q->v) return p->v < q->v ? -1 : 1;
    return 0;
}

/* Sorts keys[0 .. nk) by psimp__simplify_cmp_key, every a below nl: a counting sort on a, then
 * each line's run on its own (insertion sort when short). The order is that of one comparison
 * sort (a leads the key), at a fraction of its cost: the propagation sorts every pass. */
static psimp_result psimp__simplify_sort_keys(void *ctx, psimp__simplify_key *keys, size_t nk, size_t nl)
{
    psimp_index *first = PSIMP__CAST(psimp_index *, psimp__calloc_array(ctx, nl + 2, sizeof(psimp_index)));
    psimp__simplify_key *tmp = PSIMP__CAST(psimp__simplify_key *, psimp__alloc_array(ctx, nk ? nk : 1, sizeof(*keys)));
    psimp_result r = PSIMP_OK;
    size_t i, l;
    if (!first || !tmp) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < nk; ++i) first[keys[i].a + 2]++;
    for (l = 0; l < nl; ++l) first[l + 2] += first[l + 1];
    for (i = 0; i < nk; ++i) tmp[first[keys[i].a + 1]++] = keys[i];
    if (nk) memcpy(keys, tmp, nk * sizeof(*keys));
    for (l = 0; l < nl && r == PSIMP_OK; ++l) { /* run l is [first[l], first[l + 1]) */
        size_t lo = first[l], hi = first[l + 1], x, y;
        if (hi - lo > 16) { r = psimp__sort(ctx, keys + lo, hi - lo, sizeof(*keys), psimp__simplify_cmp_key, NULL); continue; }
        for (x = lo + 1; x < hi; ++x) {
            psimp__simplify_key t = keys[x];
            for (y = x; y > lo && psimp__simplify_cmp_key(&keys[y - 1], &t, NULL) > 0; --y) keys[y] = keys[y - 1];
            keys[y] = t;
        }
    }
done:
    psimp__free(ctx, first, (nl + 2) * sizeof(psimp_index));
    psimp__free(ctx, tmp, (nk ? nk : 1) * sizeof(*keys));
    return r;
}

/* The lines the unions since the last full scan touched (g->tl, see psimp__simplify_propagate):
 * 1 for a root line that took one or a line through a root vertex that did, 2 for the other
 * lines through a vertex on those (the vertex may have moved along them). */
static void psimp__simplify_touched(psimp__simplify_merge *g)
{
    size_t i, v, a;
    for (i = 0; i < g->nl; ++i) g->tl[i] = (unsigned char)(g->lpar[i] == (psimp_index)i && g->aff_l[i]);
    for (v = 0; v < g->nv; ++v)
        if (g->aff_v[v] && g->vpar[v] == (psimp_index)v)
            for (a = g->vl_first[v]; a < g->vl_first[v + 1]; ++a) g->tl[g->vl[a]] = 1;
    for (v = 0; v < g->nv; ++v) {
        int hit = 0;
        for (a = g->vl_first[v]; a < g->vl_first[v + 1] && !hit; ++a) hit = g->tl[g->vl[a]] == 1;
        if (hit)
            for (a = g->vl_first[v]; a < g->vl_first[v + 1]; ++a) if (!g->tl[g->vl[a]]) g->tl[g->vl[a]] = 2;
    }
}

/* Root vertex -> root lines over the edges that did not collapse, and root positions from the
 * most transverse pair of their lines (after a full scan, only where unions touched lines). */
static psimp_result psimp__simplify_incidence(const psimp_partition *p, const psimp__simplify_work *w,
                                              psimp__simplify_merge *g)
{
    size_t h, m = 0, v;
    psimp_index *keys, *vals;
    psimp_result r;
    keys = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, 2 * p->halfedge_count + 1, sizeof(psimp_index)));
    vals = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, 2 * p->halfedge_count + 1, sizeof(psimp_index)));
    if (!keys || !vals) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_index u, d, l;
        if (!w->he[h].first) continue; /* each edge once: its twin gives the same pairs */
        u = psimp__simplify_find(g->vpar, p->halfedges[h].origin);
        d = psimp__simplify_find(g->vpar, w->he[h].d);
        l = psimp__simplify_find(g->lpar, p->halfedges[h].line);
        if (u == d) continue;
        keys[m] = u; vals[m++] = l;
        keys[m] = d; vals[m++] = l;
    }
    psimp__free(g->ctx, g->vl_first, (g->nv + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, g->vl, g->vl_cap * sizeof(psimp_index));
    g->vl_first = NULL; g->vl = NULL; g->vl_cap = 0;
    if ((r = psimp__simplify_csr(g->ctx, g->nv, keys, vals, m, &g->vl_first, &g->vl, &g->vl_cap, 0)) != PSIMP_OK) goto done;
    if (g->restricted) psimp__simplify_touched(g);
    for (v = 0; v < g->nv; ++v) {
        size_t a, b, n = g->vl_first[v + 1] - g->vl_first[v];
        double best = -1.0;
        if (g->restricted) { /* elsewhere the lines and the members are those of the last pass */
            int touched = 0;
            for (a = g->vl_first[v]; a < g->vl_first[v + 1] && !touched; ++a) touched = g->tl[g->vl[a]];
            if (!touched) continue;
        }
        g->qok[v] = 0;
        if (g->vpar[v] != v || n < 2) continue;
        for (a = g->vl_first[v]; a < g->vl_first[v + 1]; ++a)
            for (b = a + 1; b < g->vl_first[v + 1]; ++b) {
                psimp_point2 q = psimp_line2_meet(psimp__simplify_L(g->Lrep + 3 * g->vl[a]),
                                                  psimp__simplify_L(g->Lrep + 3 * g->vl[b]));
                if (fabs(q.w) > best && q.w != 0.0) {
                    best = fabs(q.w);
                    g->Q[2 * v] = q.x / q.w;
                    g->Q[2 * v + 1] = q.y / q.w;
                }
            }
        g->qok[v] = (unsigned char)(best > 0.0 && psimp__isfinite(g->Q[2 * v]) && psimp__isfinite(g->Q[2 * v + 1]));
    }
    r = PSIMP_OK;
done:
    psimp__free(g->ctx, keys, (2 * p->halfedge_count + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, vals, (2 * p->halfedge_count + 1) * sizeof(psimp_index));
    return r;
}

/* Parameter of point (x, y) along the direction (b, -a) of line l. */
static double psimp__simplify_param(const double *l, const double *q) { return q[0] * l[1] - q[1] * l[0]; }

/* One propagation pass (the stack of 6.4, processed in passes): lines within d_l at a vertex
 * fuse; two lines sharing two vertices fuse those points or the lines; two vertices of a line
 * closer than d_p fuse. *changed tells whether anything merged. Once a pass has scanned every
 * key, the next ones scan only the lines that unions since touched (a root line that took one,
 * a line through a root vertex that did, and the other lines through a vertex on those, along
 * which it may have moved) and the vertices on them: elsewhere nothing changed, so nothing new
 * can merge (the same tests on the same values, the same locks). */
static psimp_result psimp__simplify_propagate(const psimp_partition *p, const psimp__simplify_work *w,
                                              const psimp__simplify_params *pr, psimp__simplify_merge *g, int *changed)
{
    psimp__simplify_key *keys = NULL;
    size_t nk = 0, cap = 0, v, a, b, i;
    psimp_result r;
    const unsigned char *tl = g->restricted ? g->tl : NULL;
    *changed = 0;
    if ((r = psimp__simplify_incidence(p, w, g)) != PSIMP_OK) return r;
    g->forced = 0; /* lines meeting within d_l and points closer than fuse_p: decisions */
    for (v = 0; v < g->nv; ++v) {
        int touched = !tl;
        for (a = g->vl_first[v]; a < g->vl_first[v + 1] && !touched; ++a) touched = tl[g->vl[a]];
        if (!touched) continue;
        for (a = g->vl_first[v]; a < g->vl_first[v + 1]; ++a)
            for (b = a + 1; b < g->vl_first[v + 1]; ++b)
                if (psimp__simplify_line_dist(g->Lrep + 3 * g->vl[a], g->Lrep + 3 * g->vl[b]) < pr->fuse_l)
                    *changed |= psimp__simplify_unite_lines(g, g->vl[a], g->vl[b]);
    }
    if (*changed) return PSIMP_OK;
    /* pairs of lines at two vertices, and vertices along each line (the keys counted first) */
    for (v = 0; v < g->nv; ++v) {
        size_t n = g->vl_first[v + 1] - g->vl_first[v];
        if (g->qok[v]) nk += n * (n + 1) / 2;
    }
    if ((r = PSIMP__GROW(g->ctx, keys, cap, nk ? nk : 1)) != PSIMP_OK) return r;
    nk = 0;
    for (v = 0; v < g->nv; ++v) {
        if (!g->qok[v]) continue;
        for (a = g->vl_first[v]; a < g->vl_first[v + 1]; ++a) {
            for (b = a; b < g->vl_first[v + 1]; ++b) {
                psimp__simplify_key k;
                if (tl && !tl[g->vl[a]] && !tl[g->vl[b]]) continue;
                k.a = g->vl[a]; k.b = b == a ? PSIMP_NONE : g->vl[b]; k.v = (psimp_index)v; k.pad = 0;
                k.t = b == a ? psimp__simplify_param(g->Lrep + 3 * k.a, g->Q + 2 * v) : 0.0;
                keys[nk++] = k;
            }
        }
    }
    if (r == PSIMP_OK) r = psimp__simplify_sort_keys(g->ctx, keys, nk, g->nl);
    if (!tl) { /* every key is scanned: from here on only what the unions touch */
        memset(g->aff_l, 0, g->nl);
        memset(g->aff_v, 0, g->nv);
        g->restricted = 1;
    }
    for (i = 1; i < nk && r == PSIMP_OK; ++i) {
        const psimp__simplify_key *x = &keys[i - 1], *y = &keys[i];
        if (x->a != y->a || x->b != y->b || x->v == y->v) continue;
        if (x->b == PSIMP_NONE) {
            g->forced = 0;
            if (y->t - x->t < pr->fuse_p) *changed |= psimp__simplify_unite_vertices(g, x->v, y->v);
        } else {
            double dx = g->Q[2 * x->v] - g->Q[2 * y->v], dy = g->Q[2 * x->v + 1] - g->Q[2 * y->v + 1];
            double dp = sqrt(dx * dx + dy * dy) / pr->d_p;
            double dl = psimp__simplify_line_dist(g->Lrep + 3 * x->a, g->Lrep + 3 * x->b) / pr->d_l;
            g->forced = 1; /* two lines sharing two vertices: a merge is required */
            /* both vertices lie on both lines: whichever pair is closer, relative to its
             * tolerance, is one (a short sliver collapsed at both ends joins its two lines) */
            if (dp <= dl) {
                *changed |= psimp__simplify_unite_vertices(g, x->v, y->v);
            } else {
                *changed |= psimp__simplify_unite_lines(g, x->a, x->b);
            }
        }
    }
    psimp__free(g->ctx, keys, cap * sizeof(*keys));
    return r;
}

/* ---- rebuild of the partition after the merges ---------------------------- */

typedef struct psimp__simplify_cycles {
    void *ctx;
    psimp_index *cv, *cl;   /* entries: vertex (root), line (root) of the edge leaving it */
    size_t n, cap;
    psimp_index *fo;        /* face offsets, nf + 1 */
    size_t nf, fo_cap;
} psimp__simplify_cycles;

static void psimp__simplify_cycles_free(psimp__simplify_cycles *c)
{
    psimp__free(c->ctx, c->cv, c->cap * sizeof(psimp_index));
    psimp__free(c->ctx, c->cl, c->cap * sizeof(psimp_index));
    psimp__free(c->ctx, c->fo, c->fo_cap * sizeof(psimp_index));
    c->cv = c->cl = c->fo = NULL;
    c->n = c->cap = c->nf = c->fo_cap = 0;
}

static psimp_result psimp__simplify_cycles_push(psimp__simplify_cycles *c, psimp_index v, psimp_index l)
{
    if (c->n + 1 > c->cap) {
        size_t nc = c->cap ? 2 * c->cap : 256;
        psimp_index *a = PSIMP__CAST(psimp_index *, psimp__realloc(c->ctx, c->cv, c->cap * sizeof(psimp_index), nc * sizeof(psimp_index)));
        if (!a) return PSIMP_ERR_OUT_OF_MEMORY;
        c->cv = a;
        a = PSIMP__CAST(psimp_index *, psimp__realloc(c->ctx, c->cl, c->cap * sizeof(psimp_index), nc * sizeof(psimp_index)));
        if (!a) return PSIMP_ERR_OUT_OF_MEMORY; /* cv already grown: cap stays, both freed at cap */
        c->cl = a;
        c->cap = nc;
    }
    c->cv[c->n] = v;
    c->cl[c->n++] = l;
    return PSIMP_OK;
}

static psimp_result psimp__simplify_cycles_close(psimp__simplify_cycles *c)
{
    psimp_result r = PSIMP__GROW(c->ctx, c->fo, c->fo_cap, c->nf + 2);
    if (r != PSIMP_OK) return r;
    if (c->nf == 0) c->fo[0] = 0;
    c->fo[++c->nf] = (psimp_index)c->n;
    return PSIMP_OK;
}

static void psimp__simplify_remove_at(psimp_index *tv, psimp_index *tl, size_t *n, size_t at)
{
    memmove(tv + at, tv + at + 1, (*n - at - 1) * sizeof(*tv));
    memmove(tl + at, tl + at + 1, (*n - at - 1) * sizeof(*tl));
    --*n;
}

/* Removes collapsed edges, dead vertices and spikes from one mapped face cycle (in place).
 * Entry k is the edge from tv[k] to tv[k + 1] on line tl[k]. Returns the new length. */
static size_t psimp__simplify_clean_cycle(psimp_index *tv, psimp_index *tl, size_t n, const unsigned char *alive)
{
    int again = 1;
    while (again && n >= 2) {
        size_t k;
        again = 0;
        for (k = 0; k < n && n >= 2; ++k) {
            size_t k1 = (k + 1) % n, k2 = (k + 2) % n;
            if (tv[k] == tv[k1] || !alive[tv[k]]) {
                psimp__simplify_remove_at(tv, tl, &n, k); /* collapsed edge, or a vertex left with one line */
            } else if (n >= 3 && tv[k] == tv[k2]) {       /* spike v -> w -> v: drop both edges */
                psimp__simplify_remove_at(tv, tl, &n, k1 > k ? k1 : k);
                psimp__simplify_remove_at(tv, tl, &n, k1 > k ? k : k1);
            } else {
                continue;
            }
            again = 1;
            break;
        }
    }
    return n;
}

/* Maps every face through the unions, cleans it and keeps it if it still bounds an area. */
static psimp_result psimp__simplify_map_faces(const psimp_partition *p, psimp__simplify_merge *g,
                                              psimp__simplify_cycles *c)
{
    size_t f, maxc = 0, k;
    psimp_index *tv, *tl;
    psimp_result r = PSIMP_OK;
    for (f = 0; f < p->face_count; ++f) if (p->faces[f].count > maxc) maxc = p->faces[f].count;
    tv = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, maxc + 1, sizeof(psimp_index)));
    tl = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, maxc + 1, sizeof(psimp_index)));
    if (!tv || !tl) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (f = 0; f < p->face_count && r == PSIMP_OK; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        size_t n = fc->count, a, b, lines = 0;
        double area = 0.0;
        for (k = 0; k < n; ++k) {
            tv[k] = psimp__simplify_find(g->vpar, p->halfedges[fc->first + k].origin);
            tl[k] = psimp__simplify_find(g->lpar, p->halfedges[fc->first + k].line);
        }
        n = psimp__simplify_clean_cycle(tv, tl, n, g->qok);
        if (n < 3) continue;
        for (a = 0; a < n && lines < 3; ++a) {
            for (b = 0; b < a && tl[b] != tl[a]; ++b) {}
            if (b == a) ++lines;
        }
        for (k = 0; k < n; ++k) {
            const double *x = g->Q + 2 * tv[k], *y = g->Q + 2 * tv[(k + 1) % n];
            area += x[0] * y[1] - y[0] * x[1];
        }
        if (lines < 3 || !(area > 0.0)) continue;
        for (k = 0; k < n && r == PSIMP_OK; ++k) r = psimp__simplify_cycles_push(c, tv[k], tl[k]);
        if (r == PSIMP_OK) r = psimp__simplify_cycles_close(c);
    }
done:
    psimp__free(g->ctx, tv, (maxc + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, tl, (maxc + 1) * sizeof(psimp_index));
    return r;
}

/* Finds (t, v) in keys[lo, hi) sorted by psimp__simplify_cmp_key; returns hi when absent. */
static size_t psimp__simplify_bsearch(const psimp__simplify_key *keys, size_t lo, size_t hi, const psimp__simplify_key *k)
{
    size_t end = hi;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        int c = psimp__simplify_cmp_key(&keys[mid], k, NULL);
        if (c == 0) return mid;
        if (c < 0) lo = mid + 1;
        else hi = mid;
    }
    return end;
}

/* Splits every edge at the vertices of its line lying strictly between its ends (after fusions
 * the two sides of a merged line carry the vertices of both, and a vertex can slide along a line
 * through it). Only lines where that can happen are looked at: merged lines, and the lines through
 * a merged vertex or through a vertex on a merged line (the vertex moves along them); on the
 * others every vertex sits where it was, and their edges keep their ends. Uses g->vl, the
 * incidence of the last propagation pass (after every union). */
static psimp_result psimp__simplify_split(psimp__simplify_merge *g, const psimp__simplify_cycles *in,
                                          psimp__simplify_cycles *out)
{
    psimp__simplify_key *keys = NULL;
    psimp_index *lfirst = NULL;
    /* merged: 1 for a merged root line, 2 for a line a vertex may slide along (both are split);
     * vm: a root vertex that merged or lies on a merged line */
    unsigned char *merged = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, g->nl ? g->nl : 1, 1));
    unsigned char *vm = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, g->nv ? g->nv : 1, 1));
    size_t nk = 0, cap = 0, f, k, i, a;
    psimp_result r = PSIMP_OK;
    if (!merged || !vm) {
        psimp__free(g->ctx, merged, g->nl ? g->nl : 1);
        psimp__free(g->ctx, vm, g->nv ? g->nv : 1);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < g->nl; ++i)
        if (g->lpar[i] != (psimp_index)i) merged[psimp__simplify_find(g->lpar, (psimp_index)i)] = 1;
    for (i = 0; i < g->nv; ++i)
        if (g->vpar[i] != (psimp_index)i) vm[psimp__simplify_find(g->vpar, (psimp_index)i)] = 1;
    for (i = 0; i < g->nv; ++i) /* a vertex on a merged line moves too */
        for (a = g->vl_first[i]; a < g->vl_first[i + 1] && !vm[i]; ++a) vm[i] = (unsigned char)(merged[g->vl[a]] == 1);
    for (i = 0; i < g->nv; ++i)
        if (vm[i])
            for (a = g->vl_first[i]; a < g->vl_first[i + 1]; ++a) if (!merged[g->vl[a]]) merged[g->vl[a]] = 2;
    /* the vertices of each such line that the surviving faces use, sorted along the line */
    for (f = 0; f < in->nf && r == PSIMP_OK; ++f) {
        size_t s = in->fo[f], n = in->fo[f + 1] - s;
        for (k = 0; k < 2 * n; ++k) {
            psimp__simplify_key kk;
            if (!merged[in->cl[s + k / 2]]) continue;
            if ((r = PSIMP__GROW(g->ctx, keys, cap, nk + 1)) != PSIMP_OK) break;
            kk.a = in->cl[s + k / 2]; kk.b = PSIMP_NONE; kk.pad = 0;
            kk.v = in->cv[s + (k / 2 + (k & 1)) % n];
            kk.t = psimp__simplify_param(g->Lrep + 3 * kk.a, g->Q + 2 * kk.v);
            keys[nk++] = kk;
        }
    }
    if (r == PSIMP_OK) r = psimp__simplify_sort_keys(g->ctx, keys, nk, g->nl);
    if (r != PSIMP_OK) goto done;
    for (i = 0, k = 0; i < nk; ++i)
        if (k == 0 || psimp__simplify_cmp_key(&keys[i], &keys[k - 1], NULL) != 0) keys[k++] = keys[i];
    nk = k;
    lfirst = PSIMP__CAST(psimp_index *, psimp__calloc_array(g->ctx, g->nl + 1, sizeof(psimp_index)));
    if (!lfirst) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < nk; ++i) lfirst[keys[i].a + 1]++;
    for (i = 0; i < g->nl; ++i) lfirst[i + 1] += lfirst[i];
    for (f = 0; f < in->nf && r == PSIMP_OK; ++f) {
        size_t s = in->fo[f], n = in->fo[f + 1] - s;
        for (k = 0; k < n && r == PSIMP_OK; ++k) {
            psimp_index u = in->cv[s + k], d = in->cv[s + (k + 1) % n], l = in->cl[s + k];
            psimp__simplify_key ku, kd;
            size_t iu, id, lo = lfirst[l], hi = lfirst[l + 1];
            if ((r = psimp__simplify_cycles_push(out, u, l)) != PSIMP_OK) break;
            if (!merged[l]) continue;
            ku.a = kd.a = l; ku.b = kd.b = PSIMP_NONE; ku.pad = kd.pad = 0;
            ku.v = u; ku.t = psimp__simplify_param(g->Lrep + 3 * l, g->Q + 2 * u);
            kd.v = d; kd.t = psimp__simplify_param(g->Lrep + 3 * l, g->Q + 2 * d);
            iu = psimp__simplify_bsearch(keys, lo, hi, &ku);
            id = psimp__simplify_bsearch(keys, lo, hi, &kd);
            if (iu == hi || id == hi) continue;
            if (iu < id) for (i = iu + 1; i < id && r == PSIMP_OK; ++i) r = psimp__simplify_cycles_push(out, keys[i].v, l);
            else for (i = iu; i > id + 1 && r == PSIMP_OK; --i) r = psimp__simplify_cycles_push(out, keys[i - 1].v, l);
        }
        if (r == PSIMP_OK) r = psimp__simplify_cycles_close(out);
    }
done:
    psimp__free(g->ctx, keys, cap * sizeof(*keys));
    psimp__free(g->ctx, lfirst, (g->nl + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, merged, g->nl ? g->nl : 1);
    psimp__free(g->ctx, vm, g->nv ? g->nv : 1);
    return r;
}

static void psimp__simplify_partition_release(psimp_partition *q)
{
    /* frees what a rebuild allocated; segments belong to the source partition */
    void *c = q->alloc_ctx;
    psimp__free(c, q->lines, q->line_count * sizeof(*q->lines));
    psimp__free(c, q->vertices, q->vertex_count * sizeof(*q->vertices));
    psimp__free(c, q->halfedges, q->halfedge_count * sizeof(*q->halfedges));
    psimp__free(c, q->faces, q->face_count * sizeof(*q->faces));
    psimp__free(c, q->line_segments, q->line_segment_count * sizeof(*q->line_segments));
    q->lines = NULL; q->vertices = NULL; q->halfedges = NULL; q->faces = NULL; q->line_segments = NULL;
}

/* Lines of the rebuilt partition: root coordinates, summed fidelity (M_f = M_i + M_j), the union
 * of the segments in the order of the old lines. newl maps old roots to new indices. */
static psimp_result psimp__simplify_build_lines(const psimp_partition *p, psimp__simplify_merge *g,
                                                const psimp_index *newl, size_t nl, psimp_partition *q)
{
    size_t i, k, total = 0;
    psimp_index *fill;
    q->lines = PSIMP__CAST(psimp_partition_line *, psimp__calloc_array(q->alloc_ctx, nl, sizeof(*q->lines)));
    fill = PSIMP__CAST(psimp_index *, psimp__calloc_array(q->alloc_ctx, nl + 1, sizeof(psimp_index)));
    if (!q->lines || !fill) {
        psimp__free(q->alloc_ctx, fill, (nl + 1) * sizeof(psimp_index));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    q->line_count = nl;
    for (i = 0; i < p->line_count; ++i) {
        psimp_index r = psimp__simplify_find(g->lpar, (psimp_index)i), n = newl[r];
        psimp_partition_line *d = &q->lines[n == PSIMP_NONE ? 0 : n];
        if (n == PSIMP_NONE) continue;
        d->line = psimp__simplify_L(g->Lrep + 3 * r);
        for (k = 0; k < 6; ++k) d->fidelity[k] += p->lines[i].fidelity[k];
        d->segment_count += p->lines[i].segment_count;
        d->is_boundary |= p->lines[i].is_boundary;
        total += p->lines[i].segment_count;
    }
    for (i = 0; i < nl; ++i) fill[i + 1] = fill[i] + q->lines[i].segment_count;
    for (i = 0; i < nl; ++i) q->lines[i].segment_first = fill[i];
    q->line_segments = PSIMP__CAST(psimp_index *, psimp__alloc_array(q->alloc_ctx, total, sizeof(psimp_index)));
    if (total && !q->line_segments) {
        psimp__free(q->alloc_ctx, fill, (nl + 1) * sizeof(psimp_index));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    q->line_segment_count = total;
    for (i = 0; i < p->line_count; ++i) {
        psimp_index n = newl[psimp__simplify_find(g->lpar, (psimp_index)i)];
        if (n == PSIMP_NONE) continue;
        for (k = 0; k < p->lines[i].segment_count; ++k)
            q->line_segments[fill[n]++] = p->line_segments[p->lines[i].segment_first + k];
    }
    psimp__free(q->alloc_ctx, fill, (nl + 1) * sizeof(psimp_index));
    return PSIMP_OK;
}

/* Vertices (the pair of their lines in pair0 when it has one and both are there, else the most
 * transverse pair), faces, half-edges and twins from the cycles. */
static psimp_result psimp__simplify_build_topology(const psimp__simplify_cycles *c, const psimp_index *newv,
                                                   const psimp_index *newl, size_t nv, psimp_partition *q,
                                                   unsigned char *badv, const psimp_index *pair0)
{
    void *ctx = q->alloc_ctx;
    psimp_index *keys = NULL, *vals = NULL, *first = NULL, *items = NULL, *ofirst = NULL, *oh = NULL;
    unsigned char *thru = NULL;
    uint64_t *ends = NULL;
    size_t items_cap = 0, oh_cap = 0, f, k, h, v, nh = c->n;
    psimp_result r = PSIMP_OK;
    q->vertices = PSIMP__CAST(psimp_partition_vertex *, psimp__alloc_array(ctx, nv, sizeof(*q->vertices)));
    q->faces = PSIMP__CAST(psimp_partition_face *, psimp__alloc_array(ctx, c->nf, sizeof(*q->faces)));
    q->halfedges = PSIMP__CAST(psimp_partition_halfedge *, psimp__alloc_array(ctx, nh, sizeof(*q->halfedges)));
    keys = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, 2 * nh, sizeof(psimp_index)));
    vals = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, 2 * nh, sizeof(psimp_index)));
    ends = PSIMP__CAST(uint64_t *, psimp__alloc_array(ctx, nh, sizeof(uint64_t))); /* origin << 32 | destination */
    if (!q->vertices || !q->faces || !q->halfedges || !keys || !vals || !ends) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    q->vertex_count = nv; q->face_count = c->nf; q->halfedge_count = nh;
    for (f = 0; f < c->nf; ++f) {
        size_t s = c->fo[f], n = c->fo[f + 1] - s;
        q->faces[f].first = (psimp_index)s;
        q->faces[f].count = (psimp_index)n;
        for (k = 0; k < n; ++k) {
            psimp_partition_halfedge *e = &q->halfedges[s + k];
            e->origin = newv[c->cv[s + k]];
            e->line = newl[c->cl[s + k]];
            e->face = (psimp_index)f;
            e->twin = PSIMP_NONE;
            keys[2 * (s + k)] = e->origin; vals[2 * (s + k)] = e->line;
            keys[2 * (s + k) + 1] = newv[c->cv[s + (k + 1) % n]]; vals[2 * (s + k) + 1] = e->line;
            ends[s + k] = ((uint64_t)e->origin << 32) | keys[2 * (s + k) + 1];
        }
    }
    if ((r = psimp__simplify_csr(ctx, nv, keys, vals, 2 * nh, &first, &items, &items_cap, 0)) != PSIMP_OK) goto done;
    /* lines that run straight through a vertex (flat corner) or are box lines are preferred in
     * its defining pair: a flat corner on a line off the vertex would be a reflex corner */
    thru = PSIMP__CAST(unsigned char *, psimp__calloc_array(ctx, items_cap, 1));
    if (!thru) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (f = 0; f < c->nf; ++f) {
        size_t s = c->fo[f], n = c->fo[f + 1] - s, a;
        for (k = 0; k < n; ++k) {
            psimp_index vv = newv[c->cv[s + k]], l = newl[c->cl[s + k]];
            if (newl[c->cl[s + (k + n - 1) % n]] != l) continue;
            for (a = first[vv]; a < first[vv + 1]; ++a) if (items[a] == l) thru[a] = 1;
        }
    }
    for (v = 0; v < nv; ++v)
        for (k = first[v]; k < first[v + 1]; ++k) thru[k] |= (unsigned char)(q->lines[items[k]].is_boundary != 0);
    for (v = 0; v < nv; ++v) {
        size_t a, b;
        double best = -1.0;
        psimp_partition_vertex *pv = &q->vertices[v];
        pv->line0 = pv->line1 = PSIMP_NONE;
        pv->x = pv->y = 0.0;
        if (pair0 && pair0[2 * v] != PSIMP_NONE) { /* p's pair, when both lines are still there */
            int h0 = 0, h1 = 0;
            for (a = first[v]; a < first[v + 1]; ++a) { h0 |= items[a] == pair0[2 * v]; h1 |= items[a] == pair0[2 * v + 1]; }
            if (h0 && h1) {
                psimp_point2 m = psimp_line2_meet(q->lines[pair0[2 * v]].line, q->lines[pair0[2 * v + 1]].line);
                if (m.w != 0.0) {
                    pv->line0 = pair0[2 * v]; pv->line1 = pair0[2 * v + 1];
                    pv->x = m.x / m.w; pv->y = m.y / m.w;
                    continue;
                }
            }
        }
        for (a = first[v]; a < first[v + 1]; ++a)
            for (b = a + 1; b < first[v + 1]; ++b) {
                psimp_point2 m = psimp_line2_meet(q->lines[items[a]].line, q->lines[items[b]].line);
                double score = fabs(m.w) * (thru[a] ? 4.0 : 1.0) * (thru[b] ? 4.0 : 1.0);
                if (score > best && m.w != 0.0) {
                    best = score;
                    pv->line0 = items[a]; pv->line1 = items[b];
                    pv->x = m.x / m.w; pv->y = m.y / m.w;
                }
            }
        if (pv->line0 == PSIMP_NONE) { /* one line left: not a vertex; its merges are undone */
            badv[v] = 1;
            pv->line0 = pv->line1 = items[first[v]];
        }
    }
    /* twins: the half-edges by origin (ascending within each origin); the twin of u -> d is the
     * first d -> u in d's run; two u -> d are a fold */
    for (h = 0; h < nh; ++h) { keys[h] = (psimp_index)(ends[h] >> 32); vals[h] = (psimp_index)h; }
    if ((r = psimp__simplify_csr(ctx, nv, keys, vals, nh, &ofirst, &oh, &oh_cap, 1)) != PSIMP_OK) goto done;
    for (h = 0; h < nh; ++h) {
        psimp_index u = (psimp_index)(ends[h] >> 32), d = (psimp_index)(ends[h] & 0xFFFFFFFFu);
        size_t a;
        for (a = ofirst[u]; a < ofirst[u + 1]; ++a)
            if (oh[a] != h && (ends[oh[a]] & 0xFFFFFFFFu) == d) { badv[u] = 1; badv[d] = 1; }
        for (a = ofirst[d]; a < ofirst[d + 1]; ++a)
            if ((ends[oh[a]] & 0xFFFFFFFFu) == u) { q->halfedges[h].twin = oh[a]; break; }
    }
done:
    psimp__free(ctx, ofirst, (nv + 1) * sizeof(psimp_index));
    psimp__free(ctx, oh, oh_cap * sizeof(psimp_index));
    psimp__free(ctx, keys, 2 * nh * sizeof(psimp_index));
    psimp__free(ctx, vals, 2 * nh * sizeof(psimp_index));
    psimp__free(ctx, ends, nh * sizeof(uint64_t));
    psimp__free(ctx, first, (nv + 1) * sizeof(psimp_index));
    psimp__free(ctx, items, items_cap * sizeof(psimp_index));
    psimp__free(ctx, thru, items_cap);
    return r;
}

/* The rebuilt partition q from p and the merges; q's segments are p's (not copied). */
static void psimp__simplify_write_back(psimp_partition *p, const double *L, const double *P);

/* After fusions, the extra lines of every fused vertex are refitted through it (as in the
 * descent), then vertex coordinates follow: fused points become concurrent to rounding.
 * moved[i] (q's lines): line i ended farther than 4 max(d_p, d_l) from where the rebuild put it,
 * more than following a point fusion asks (psimp__simplify_lock_bad traces bad spots back along
 * such lines). */
static psimp_result psimp__simplify_polish(psimp_partition *q, const psimp__simplify_params *pr,
                                           unsigned char *moved)
{
    psimp__simplify_work w;
    size_t i;
    double last = HUGE_VAL;
    const double far_move = 4.0 * (pr->d_p > pr->d_l ? pr->d_p : pr->d_l);
    psimp_result r = psimp__simplify_work_init(q, pr, &w, 0); /* incidences only: no triplets */
    if (r == PSIMP_OK) {
        for (i = 0; i < w.nl; ++i) w.step[i] = w.cur[i] = q->lines[i].is_boundary ? 0.0 : 1.0;
        /* refits are coupled when a refitted line defines a fused point of another refitted line:
         * iterate (Gauss-Seidel on the incidences) until every fused point is on its lines, or
         * until the worst miss shrinks by less than a tenth a pass: measured, most rebuilds ran all
         * 64 passes, a tenth of the whole run, stuck at 1.35e-14 (rounding) or creeping down from
         * 1e-6 by 1e-9 a pass (a spot that cannot close; the check then decides) */
        for (i = 0; i < 64; ++i) {
            size_t v, a;
            double worst = 0.0;
            psimp__simplify_project(q, &w);
            psimp__simplify_positions(q, &w);
            for (v = 0; v < w.nv; ++v)
                for (a = w.vl_first[v]; a < w.vl_first[v + 1]; ++a) {
                    const double *l = w.L + 3 * w.vl[a];
                    double d = fabs(l[0] * w.P[2 * v] + l[1] * w.P[2 * v + 1] + l[2]);
                    if (d > worst) worst = d;
                }
            if (i >= 2 && (worst < 1e-14 || worst > 0.9 * last)) break;
            last = worst;
        }
        for (i = 0; i < w.nl; ++i) {
            double x[3];
            x[0] = q->lines[i].line.a; x[1] = q->lines[i].line.b; x[2] = q->lines[i].line.c;
            moved[i] = (unsigned char)(psimp__simplify_line_dist(x, w.L + 3 * i) > far_move);
        }
        psimp__simplify_write_back(q, w.L, w.P);
    }
    psimp__simplify_work_free(&w);
    return r;
}

/* Marks rebuilt vertices that cannot stay: farther than a third of the check tolerance from the
 * line of one of their edges, or on a face that is not strictly convex; then locks their merged
 * groups (vertices and lines) for the next attempt, and those back along the lines the polish
 * moved (`moved`, see psimp__simplify_polish). *out_bad counts the marked vertices. */
static psimp_result psimp__simplify_lock_bad(const psimp_partition *p, psimp__simplify_merge *g,
                                             const psimp_index *newv, const psimp_index *newl,
                                             const psimp_partition *q, unsigned char *badv, size_t *out_bad,
                                             const unsigned char *moved)
{
    unsigned char *badl = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, q->line_count + 1, 1));
    unsigned char *multi = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, q->vertex_count + 1, 1));
    double *err = PSIMP__CAST(double *, psimp__calloc_array(g->ctx, q->vertex_count + 1, sizeof(double)));
    const double tol = PSIMP_SIMPLIFY_TOLERANCE;
    size_t h, i, f;
    *out_bad = 0;
    if (!badl || !multi || !err) {
        psimp__free(g->ctx, badl, q->line_count + 1);
        psimp__free(g->ctx, multi, q->vertex_count + 1);
        psimp__free(g->ctx, err, (q->vertex_count + 1) * sizeof(double));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < q->vertex_count; ++i) err[i] = psimp__partition_vertex_error(q, (psimp_index)i);
    for (h = 0; h < q->halfedge_count; ++h) { /* as the check: fused points bend corners a little */
        const psimp_partition_vertex *o = &q->vertices[q->halfedges[h].origin];
        if (q->halfedges[h].line != o->line0 && q->halfedges[h].line != o->line1) multi[q->halfedges[h].origin] = 1;
    }
    for (h = 0; h < q->halfedge_count; ++h) {
        const psimp_partition_halfedge *e = &q->halfedges[h];
        psimp_index ends[2], k;
        ends[0] = e->origin; ends[1] = q->halfedges[psimp__simplify_next(q, h)].origin;
        {
            const psimp_partition_vertex *a = &q->vertices[ends[0]], *b = &q->vertices[ends[1]];
            if (!((a->x - b->x) * (a->x - b->x) + (a->y - b->y) * (a->y - b->y) >=
                  PSIMP__SIMPLIFY_ZERO_EDGE * PSIMP__SIMPLIFY_ZERO_EDGE))
                badv[ends[0]] = badv[ends[1]] = 1;
        }
        for (k = 0; k < 2; ++k) {
            const psimp_partition_vertex *v = &q->vertices[ends[k]];
            psimp_line2 l = q->lines[e->line].line;
            if (fabs(l.a * v->x + l.b * v->y + l.c) > PSIMP_SIMPLIFY_TOLERANCE / 3.0) badv[ends[k]] = 1;
            if (e->twin == PSIMP_NONE && !q->lines[e->line].is_boundary) badv[ends[k]] = 1;
        }
    }
    for (f = 0; f < q->face_count; ++f) {
        const psimp_partition_face *fc = &q->faces[f];
        int convex = 1;
        size_t k;
        for (k = 0; k < fc->count && convex; ++k) {
            psimp_index ia = q->halfedges[fc->first + k].origin, ib = q->halfedges[fc->first + (k + 1) % fc->count].origin;
            psimp_index ic = q->halfedges[fc->first + (k + 2) % fc->count].origin;
            const psimp_partition_vertex *a = &q->vertices[ia], *b = &q->vertices[ib], *c = &q->vertices[ic];
            double ux = b->x - a->x, uy = b->y - a->y, vx = c->x - b->x, vy = c->y - b->y;
            double cr = ux * vy - uy * vx, nu = sqrt(ux * ux + uy * uy), nv = sqrt(vx * vx + vy * vy), lim = 0.9e-9;
            /* the check allows 1e-9 rad beyond pi, plus rounding (more at fused points): stay just
             * inside it */
            if (nu > 0.0 && nv > 0.0) lim += 0.9 * ((err[ib] + err[ia]) / nu + (err[ib] + err[ic]) / nv);
            if (multi[ia] || multi[ib] || multi[ic]) lim += nu > 0.0 && nv > 0.0 ? 1.8 * tol / nu + 1.8 * tol / nv : 0.0;
            if (!(nu > 0.0) || !(cr >= -lim * nu * nv) || (cr <= 0.9e-9 * nu * nv && ux * vx + uy * vy < 0.0)) convex = 0;
        }
        if (!convex)
            for (k = 0; k < fc->count; ++k) badv[q->halfedges[fc->first + k].origin] = 1;
    }
    /* faces around each vertex must cover 2 pi (pi on the box, pi / 2 at its corners) */
    {
        double *sum = PSIMP__CAST(double *, psimp__calloc_array(g->ctx, q->vertex_count + 1, sizeof(double)));
        unsigned char *box = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, q->vertex_count + 1, 1));
        if (!sum || !box) {
            psimp__free(g->ctx, sum, (q->vertex_count + 1) * sizeof(double));
            psimp__free(g->ctx, box, q->vertex_count + 1);
            psimp__free(g->ctx, badl, q->line_count + 1);
            psimp__free(g->ctx, multi, q->vertex_count + 1);
            psimp__free(g->ctx, err, (q->vertex_count + 1) * sizeof(double));
            return PSIMP_ERR_OUT_OF_MEMORY;
        }
        for (f = 0; f < q->face_count; ++f) {
            const psimp_partition_face *fc = &q->faces[f];
            size_t k;
            for (k = 0; k < fc->count; ++k) {
                const psimp_partition_halfedge *e = &q->halfedges[fc->first + k];
                const psimp_partition_vertex *o = &q->vertices[e->origin];
                const psimp_partition_vertex *d = &q->vertices[q->halfedges[fc->first + (k + 1) % fc->count].origin];
                const psimp_partition_vertex *b = &q->vertices[q->halfedges[fc->first + (k + fc->count - 1) % fc->count].origin];
                double ox = d->x - o->x, oy = d->y - o->y, ix = b->x - o->x, iy = b->y - o->y;
                double a = atan2(ox * iy - oy * ix, ox * ix + oy * iy);
                if (a < 0.0) a += 2.0 * 3.14159265358979323846;
                sum[e->origin] += a;
                if (e->twin == PSIMP_NONE) {
                    box[e->origin] = 1;
                    box[q->halfedges[fc->first + (k + 1) % fc->count].origin] = 1;
                }
            }
        }
        for (i = 0; i < q->vertex_count; ++i) {
            double want = box[i] ? 3.14159265358979323846 : 2.0 * 3.14159265358979323846;
            if (box[i] && q->lines[q->vertices[i].line0].is_boundary && q->lines[q->vertices[i].line1].is_boundary)
                want = 0.5 * 3.14159265358979323846;
            if (!(fabs(sum[i] - want) <= 1e-7)) badv[i] = 1;
        }
        psimp__free(g->ctx, sum, (q->vertex_count + 1) * sizeof(double));
        psimp__free(g->ctx, box, q->vertex_count + 1);
    }
    for (i = 0; i < q->vertex_count; ++i) *out_bad += badv[i];
    /* lock the faces around every bad vertex: the merges that broke them are nearby */
    for (f = 0; f < q->face_count && *out_bad; ++f) {
        const psimp_partition_face *fc = &q->faces[f];
        size_t k, hit = 0;
        for (k = 0; k < fc->count; ++k) hit |= badv[q->halfedges[fc->first + k].origin] == 1;
        if (!hit) continue;
        for (k = 0; k < fc->count; ++k) {
            const psimp_partition_halfedge *e = &q->halfedges[fc->first + k];
            psimp_index d = q->halfedges[fc->first + (k + 1) % fc->count].origin;
            if (!badv[e->origin]) badv[e->origin] = 2;
            /* 2: a line of these faces; 3: a line through a bad vertex (what gets held) */
            if (badl[e->line] < 2) badl[e->line] = 2;
            if (badv[e->origin] == 1 || badv[d] == 1) badl[e->line] = 3;
        }
    }
    /* A line the polish moved far was refitted through a fused point that moved, maybe because
     * of another such line: the merge that started it can be several fused points away from the
     * faces that broke, out of reach of their locks, and then every later round broke the same
     * way (the 160-building bench city, seed 218: a near-collinear merge moved a line by 1.2e-4,
     * three refits on, a line through two fused points turned by 0.012 rad; 1,801 polygons out
     * where the other 47 scenes give 1,640 to 1,780). So the lines defining the fused points of
     * such a line on those faces are locked too, and so on along the chain. Measured against the
     * tree before (bench city, default options): 48 scenes of 160 buildings 81,146 -> 81,043
     * polygons out (seed 218: 1,743), 8 of 500 42,258 -> 42,194, 1,750 buildings 18,412 and
     * 18,494 -> 18,349 and 18,442; 2% more instructions on four 160-building scenes. */
    if (*out_bad) {
        int changed = 1, pass;
        for (pass = 0; pass < 64 && changed; ++pass) {
            changed = 0;
            for (h = 0; h < q->halfedge_count; ++h) {
                const psimp_partition_halfedge *e = &q->halfedges[h];
                const psimp_partition_vertex *o = &q->vertices[e->origin];
                if (e->line == o->line0 || e->line == o->line1 || !moved[e->line] || badl[e->line] < 2) continue;
                if (!badv[e->origin]) badv[e->origin] = 2;
                if (badl[o->line0] < 2) { badl[o->line0] = 2; changed = 1; }
                if (badl[o->line1] < 2) { badl[o->line1] = 2; changed = 1; }
            }
        }
    }
    for (i = 0; i < p->vertex_count && *out_bad; ++i) {
        psimp_index n = newv[psimp__simplify_find(g->vpar, (psimp_index)i)];
        if (n != PSIMP_NONE && badv[n]) g->lockv[i] = 1;
        if (g->lastv) g->lastv[i] = (unsigned char)(n != PSIMP_NONE && badv[n]);
    }
    for (i = 0; i < p->line_count && *out_bad; ++i) {
        psimp_index n = newl[psimp__simplify_find(g->lpar, (psimp_index)i)];
        if (n != PSIMP_NONE && badl[n]) g->lockl[i] = 1;
        if (g->lastl) g->lastl[i] = (unsigned char)(n != PSIMP_NONE && badl[n] == 3);
    }
    psimp__free(g->ctx, badl, q->line_count + 1);
    psimp__free(g->ctx, multi, q->vertex_count + 1);
    psimp__free(g->ctx, err, (q->vertex_count + 1) * sizeof(double));
    return PSIMP_OK;
}

static psimp_result psimp__simplify_rebuild(const psimp_partition *p, const psimp__simplify_params *pr,
                                            psimp__simplify_merge *g, psimp_partition *q, size_t *out_bad)
{
    psimp__simplify_cycles c0, c1;
    psimp_index *newv = NULL, *newl = NULL;
    unsigned char *badv = NULL;
    psimp_index *pair0 = NULL, *cnt = NULL, *lcnt = NULL; /* p's pairs; p's vertices, lines per q's */
    unsigned char *moved = NULL;                          /* q's lines the polish moved far */
    size_t i, nv = 0, nl = 0;
    psimp_result r;
    memset(&c0, 0, sizeof(c0)); memset(&c1, 0, sizeof(c1));
    c0.ctx = c1.ctx = g->ctx;
    *q = *p;
    q->lines = NULL; q->vertices = NULL; q->halfedges = NULL; q->faces = NULL; q->line_segments = NULL;
    q->line_count = q->vertex_count = q->halfedge_count = q->face_count = q->line_segment_count = 0;
    if ((r = psimp__simplify_map_faces(p, g, &c0)) != PSIMP_OK) goto done;
    if ((r = psimp__simplify_split(g, &c0, &c1)) != PSIMP_OK) goto done;
    newv = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->nv, sizeof(psimp_index)));
    newl = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->nl, sizeof(psimp_index)));
    if ((g->nv && !newv) || (g->nl && !newl)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < g->nv; ++i) newv[i] = PSIMP_NONE;
    for (i = 0; i < g->nl; ++i) newl[i] = PSIMP_NONE;
    for (i = 0; i < c1.n; ++i) { newv[c1.cv[i]] = 0; newl[c1.cl[i]] = 0; }
    for (i = 0; i < g->nv; ++i) if (newv[i] == 0) newv[i] = (psimp_index)nv++;
    for (i = 0; i < g->nl; ++i) if (newl[i] == 0) newl[i] = (psimp_index)nl++;
    if (c1.nf == 0) { r = PSIMP_ERR_INTERNAL; goto done; }
    if ((r = psimp__simplify_build_lines(p, g, newl, nl, q)) != PSIMP_OK) goto done;
    badv = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, nv + 1, 1));
    if (!badv) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    /* A vertex no merge touched (no fusion, no merged line through it) keeps the lines that
     * defined it in p. Choosing the best conditioned pair again at every rebuild made a rebuild
     * of a valid partition invalid with no merge nearby: where three lines nearly meet, another
     * pair puts the vertex up to 1e-4 away, the polish refits a line through it, and a junction
     * of that line with a near-parallel one slides by metres; no lock reaches that, and one such
     * spot ended the simplification of a whole city (1,750 buildings: 21,056 polygons where
     * 18,300 is usual). Where a merged line passes, the pair is chosen again: the merge can
     * make the vertex a flat corner of another line (keeping p's pair there gave seed 7 of the
     * L + U buildings 3 more lines at lambda1 1.2). Measured with the rule below, against the
     * tree before: 48 scenes of 160 buildings 80,775 -> 80,770 polygons out, 8 of 500 42,661 ->
     * 42,207 (the largest 5,651 -> 5,383), 15 L + U buildings x 5 lambda1 2,152 -> 2,175 exact
     * right angles; 2% more instructions on four 160-building scenes. */
    pair0 = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, nv + 1, 2 * sizeof(psimp_index)));
    cnt = PSIMP__CAST(psimp_index *, psimp__calloc_array(g->ctx, nv + 1, sizeof(psimp_index)));
    lcnt = PSIMP__CAST(psimp_index *, psimp__calloc_array(g->ctx, nl + 1, sizeof(psimp_index)));
    if (!pair0 || !cnt || !lcnt) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < 2 * nv; ++i) pair0[i] = PSIMP_NONE;
    for (i = 0; i < g->nv; ++i) {
        psimp_index n = newv[psimp__simplify_find(g->vpar, (psimp_index)i)];
        if (n != PSIMP_NONE) ++cnt[n];
    }
    for (i = 0; i < g->nl; ++i) {
        psimp_index n = newl[psimp__simplify_find(g->lpar, (psimp_index)i)];
        if (n != PSIMP_NONE) ++lcnt[n];
    }
    for (i = 0; i < g->nv; ++i) {
        psimp_index n = newv[psimp__simplify_find(g->vpar, (psimp_index)i)], l0, l1, a;
        int merged = 0;
        if (n == PSIMP_NONE || cnt[n] != 1) continue;
        for (a = g->vl_first[i]; a < g->vl_first[i + 1] && !merged; ++a) {
            psimp_index m = newl[psimp__simplify_find(g->lpar, g->vl[a])];
            merged = m == PSIMP_NONE || lcnt[m] != 1;
        }
        if (merged) continue;
        l0 = newl[psimp__simplify_find(g->lpar, p->vertices[i].line0)];
        l1 = newl[psimp__simplify_find(g->lpar, p->vertices[i].line1)];
        if (l0 == PSIMP_NONE || l1 == PSIMP_NONE || l0 == l1) continue;
        pair0[2 * n] = l0; pair0[2 * n + 1] = l1;
    }
    if ((r = psimp__simplify_build_topology(&c1, newv, newl, nv, q, badv, pair0)) != PSIMP_OK) goto done;
    moved = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, nl + 1, 1));
    if (!moved) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    if ((r = psimp__simplify_polish(q, pr, moved)) != PSIMP_OK) goto done;
    if ((r = psimp__simplify_lock_bad(p, g, newv, newl, q, badv, out_bad, moved)) != PSIMP_OK) goto done;
    /* flags follow their lines into q, for every attempt: the one kept can have bad spots left
     * (the check passes them). Once, only attempts without any were mapped, and a round kept with
     * bad spots left p's flags on q's renumbered lines: lines held at random, no line active in
     * the next round (seed 205 of the 160-building bench scene stopped at 1,895 polygons; 1,678
     * with the mapping fixed). The holds (bit 1) end here: a round that reduces releases them. */
    if (g->carry_l) {
        psimp__free(g->ctx, g->carried_l, g->carried_nl);
        g->carried_nl = q->line_count ? q->line_count : 1;
        g->carried_l = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, g->carried_nl, 1));
        if (!g->carried_l) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
        for (i = 0; i < g->nl; ++i) {
            unsigned char flags = (unsigned char)((g->carry_l[i] & 2) | (g->busy && g->busy[i] ? 4 : 0) |
                                                  (g->lockc && g->lockc[i] ? 16 : 0));
            psimp_index n = flags ? newl[psimp__simplify_find(g->lpar, (psimp_index)i)] : PSIMP_NONE;
            if (n != PSIMP_NONE) g->carried_l[n] |= flags; /* bits: see psimp__simplify_round */
        }
    }
done:
    psimp__free(g->ctx, badv, nv + 1);
    psimp__free(g->ctx, pair0, (nv + 1) * 2 * sizeof(psimp_index));
    psimp__free(g->ctx, cnt, (nv + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, lcnt, (nl + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, moved, nl + 1);
    if (r != PSIMP_OK) psimp__simplify_partition_release(q);
    psimp__simplify_cycles_free(&c0);
    psimp__simplify_cycles_free(&c1);
    psimp__free(g->ctx, newv, g->nv * sizeof(psimp_index));
    psimp__free(g->ctx, newl, g->nl * sizeof(psimp_index));
    return r;
}

/* ---- Algorithm 1 ----------------------------------------------------------- */

/* Grows the locked region by one ring of faces of p: every face with a locked vertex locks all
 * its vertices and lines (lines do not spread it: one long line would lock the scene). */
static void psimp__simplify_dilate_locks(const psimp_partition *p, unsigned char *lockv, unsigned char *lockl)
{
    size_t f, k;
    unsigned char *hit = lockv; /* marks of this pass use value 2 so a ring grows once */
    for (f = 0; f < p->face_count; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        int any = 0;
        for (k = 0; k < fc->count && !any; ++k) {
            const psimp_partition_halfedge *e = &p->halfedges[fc->first + k];
            any = hit[e->origin] == 1;
        }
        if (!any) continue;
        for (k = 0; k < fc->count; ++k) {
            const psimp_partition_halfedge *e = &p->halfedges[fc->first + k];
            if (!lockv[e->origin]) lockv[e->origin] = 2;
            if (!lockl[e->line]) lockl[e->line] = 2;
        }
    }
    for (k = 0; k < p->vertex_count; ++k) if (lockv[k]) lockv[k] = 1;
    for (k = 0; k < p->line_count; ++k) if (lockl[k]) lockl[k] = 1;
}

/* Marks in g->busy the lines of every element a merge group joins (bit 3 of their flags in the
 * rebuilt partition, see psimp__simplify_activate): both lines of a line merge, every line
 * through a vertex of a point merge. Only the attempt that is kept counts. */
static void psimp__simplify_mark_busy(const psimp_partition *p, const psimp__simplify_work *w,
                                      psimp__simplify_merge *g)
{
    unsigned char *busy = g->busy;
    size_t i, a;
    memset(busy, 0, p->line_count);
    for (i = 0; i < p->line_count; ++i) {
        psimp_index rt = psimp__simplify_find(g->lpar, (psimp_index)i);
        if (rt != (psimp_index)i) { busy[i] = 1; busy[rt] = 1; }
    }
    for (i = 0; i < p->vertex_count; ++i) {
        psimp_index rt = psimp__simplify_find(g->vpar, (psimp_index)i);
        if (rt == (psimp_index)i) continue;
        for (a = w->vl_first[i]; a < w->vl_first[i + 1]; ++a) busy[w->vl[a]] = 1;
        for (a = w->vl_first[rt]; a < w->vl_first[rt + 1]; ++a) busy[w->vl[a]] = 1;
    }
}

/* Reductions(C, L): all the tests, or (end_pass) the end pass's near-collinear merges only.
 * Merged groups that would leave a vertex off its lines are locked out and the decisions
 * retried. *built: 1 when q holds a valid rebuilt partition, 0 when nothing merged, -1 when the
 * rebuild was invalid (q empty). relock_l and
 * relock_v (p's lines and vertices, or NULL): locks to start from (lines: bit 1 every merge, bit
 * 2 near-collinear merges), and, when the rebuild is invalid, the locks the retries ended with. */
static psimp_result psimp__simplify_reductions(const psimp_partition *p, const psimp__simplify_work *w,
                                               const psimp__simplify_params *pr, int end_pass,
                                               psimp_partition *q, psimp_simplify_stats *st, int *built,
                                               unsigned char *hold, unsigned char *keepv, size_t *built_held,
                                               unsigned char *relock_l, unsigned char *relock_v)
{
    psimp__simplify_merge g;
    psimp_result r = PSIMP_OK;
    unsigned char *lockv, *lockl, *prevv, *prevl, *lockc, *colm, *snapl, *snapv, *busy;
    size_t i;
    int changed, pass, attempt;
    size_t last_bad = (size_t)-1;
    *built = 0;
    memset(&g, 0, sizeof(g));
    g.ctx = p->alloc_ctx;
    lockv = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->vertex_count + 1, 1));
    lockl = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->line_count + 1, 1));
    prevv = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->vertex_count + 1, 1));
    prevl = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->line_count + 1, 1));
    lockc = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->line_count + 1, 1));
    colm = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->line_count + 1, 1));
    snapl = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->line_count + 1, 1));
    snapv = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->vertex_count + 1, 1));
    busy = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->line_count + 1, 1));
    if (!lockv || !lockl || !prevv || !prevl || !lockc || !colm || !snapl || !snapv || !busy) {
        r = PSIMP_ERR_OUT_OF_MEMORY;
        goto done;
    }
    /* locks left by undone rounds stay (the partition is the same one) */
    if (hold)
        for (i = 0; i < p->line_count; ++i) {
            lockl[i] = (unsigned char)(hold[i] & 1);
            lockc[i] = (unsigned char)((hold[i] & 16) != 0);
        }
    if (keepv) memcpy(lockv, keepv, p->vertex_count);
    if (relock_l && relock_v) {
        for (i = 0; i < p->line_count; ++i) {
            lockl[i] = (unsigned char)(lockl[i] | (relock_l[i] & 1));
            lockc[i] = (unsigned char)(lockc[i] | ((relock_l[i] >> 1) & 1));
        }
        for (i = 0; i < p->vertex_count; ++i) lockv[i] = (unsigned char)(lockv[i] | relock_v[i]);
    }
    for (attempt = 0; ; ++attempt) {
        size_t bad = 0;
        psimp__simplify_merge_free(&g);
        if ((r = psimp__simplify_merge_init(p, w, &g)) != PSIMP_OK) goto done;
        g.lockv = lockv; g.lockl = lockl;
        g.lockc = lockc; g.colm = colm;
        g.carry_l = hold;
        g.lastv = prevv; g.lastl = prevl;
        memset(prevv, 0, p->vertex_count);
        memset(prevl, 0, p->line_count);
        memset(colm, 0, p->line_count);
        psimp__simplify_decide(p, w, pr, end_pass, &g);
        for (pass = 0, changed = 1; changed && pass < 100000; ++pass)
            if ((r = psimp__simplify_propagate(p, w, pr, &g, &changed)) != PSIMP_OK) goto done;
        if (g.line_merges + g.point_merges == 0) goto done;
        if (hold) { g.busy = busy; psimp__simplify_mark_busy(p, w, &g); }
        memcpy(snapl, lockl, p->line_count);
        memcpy(snapv, lockv, p->vertex_count);
        r = psimp__simplify_rebuild(p, pr, &g, q, &bad);
        if (r == PSIMP_ERR_INTERNAL) { r = PSIMP_OK; *built = -1; goto done; }
        if (r != PSIMP_OK) goto done;
        if (bad > 0 && attempt < PSIMP__SIMPLIFY_ATTEMPTS) {
            /* bad spots near a near-collinear merge: only those merges are locked out there, and
             * the other decisions of the round keep their chance */
            int near_colm = 0;
            for (i = 0; i < p->line_count && !near_colm; ++i) near_colm = lockl[i] && !snapl[i] && colm[i];
            if (near_colm) {
                for (i = 0; i < p->line_count; ++i) if (lockl[i] && !snapl[i]) lockc[i] = 1;
                memcpy(lockl, snapl, p->line_count);
                memcpy(lockv, snapv, p->vertex_count);
                psimp__simplify_partition_release(q);
                continue;
            }
        }
        /* a retry whose locks took away less than a quarter of the bad spots left by the one
         * before will not do much better: the spots come from merges the locks do not reach (a
         * forced merge, or a fusion farther along a line through the spot), and with the held
         * lines put back psimp__simplify_round tries again from these locks. Measured against
         * ending only when none went away, over the bench city (default options): 1,750
         * buildings 12.6 s -> 10.3 s, the other scenes the same. Growing the locked region by two
         * rings of faces once instead, before ending: no better (48 scenes of 160 buildings
         * 80,749 polygons out against 80,770, 8 of 500 42,256 against 42,207), and slower (a
         * 500-building scene: 3.3 s against 2.1 s). */
        if (bad == 0 || attempt == PSIMP__SIMPLIFY_ATTEMPTS || (attempt >= 1 && 4 * bad > 3 * last_bad)) break;
        last_bad = bad;
        psimp__simplify_partition_release(q);
        /* from the second retry on, the locked region grows by a ring of faces each time: the
         * merge that broke a spot can sit a few faces away (a line merge moves all its vertices) */
        if (attempt >= 1 && attempt % 2 == 0) psimp__simplify_dilate_locks(p, lockv, lockl);
    }
    r = psimp_partition_check(q, PSIMP_SIMPLIFY_TOLERANCE, NULL);
    if (r == PSIMP_ERR_OUT_OF_MEMORY) { psimp__simplify_partition_release(q); goto done; }
    if (r != PSIMP_OK) {
        r = PSIMP_OK;
        psimp__simplify_partition_release(q);
        *built = -1;
        if (relock_l && relock_v) {
            for (i = 0; i < p->line_count; ++i) relock_l[i] = (unsigned char)(lockl[i] | (lockc[i] << 1));
            memcpy(relock_v, lockv, p->vertex_count);
        }
        /* the round is undone: what stayed broken in the last attempt (the faces around its bad
         * vertices, not the grown retry region) is held still and locked from now on */
        if (hold && keepv) {
            for (i = 0; i < p->line_count; ++i)
                if (prevl[i] && !p->lines[i].is_boundary && !(hold[i] & 1)) { hold[i] |= 1; ++*built_held; }
            for (i = 0; i < p->vertex_count; ++i)
                if (prevv[i] && !keepv[i]) { keepv[i] = 1; ++*built_held; }
            if (*built_held == 0) { /* that spot was held already: hold the whole retry region */
                for (i = 0; i < p->line_count; ++i)
                    if (lockl[i] && !p->lines[i].is_boundary && !(hold[i] & 1)) { hold[i] |= 1; ++*built_held; }
                for (i = 0; i < p->vertex_count; ++i)
                    if (lockv[i] && !keepv[i]) { keepv[i] = 1; ++*built_held; }
            }
        }
        goto done;
    }
    *built = 1;
    if (hold && keepv && g.carried_l) { /* q's flags; the holds and vertex locks are released */
        memset(hold, 0, p->line_count);
        memset(keepv, 0, p->vertex_count);
        memcpy(hold, g.carried_l, q->line_count);
    }
    st->line_merges += g.line_merges;
    st->point_merges += g.point_merges;
    st->point_removals += g.removals;
done:
    psimp__simplify_merge_free(&g);
    psimp__free(p->alloc_ctx, lockv, p->vertex_count + 1);
    psimp__free(p->alloc_ctx, lockl, p->line_count + 1);
    psimp__free(p->alloc_ctx, prevv, p->vertex_count + 1);
    psimp__free(p->alloc_ctx, prevl, p->line_count + 1);
    psimp__free(p->alloc_ctx, lockc, p->line_count + 1);
    psimp__free(p->alloc_ctx, colm, p->line_count + 1);
    psimp__free(p->alloc_ctx, snapl, p->line_count + 1);
    psimp__free(p->alloc_ctx, snapv, p->vertex_count + 1);
    psimp__free(p->alloc_ctx, busy, p->line_count + 1);
    return r;
}

/* Replaces p's arrays (not its segments) by q's. */
static void psimp__simplify_adopt(psimp_partition *p, psimp_partition *q)
{
    psimp__simplify_partition_release(p);
    p->lines = q->lines; p->line_count = q->line_count;
    p->vertices = q->vertices; p->vertex_count = q->vertex_count;
    p->halfedges = q->halfedges; p->halfedge_count = q->halfedge_count;
    p->faces = q->faces; p->face_count = q->face_count;
    p->line_segments = q->line_segments; p->line_segment_count = q->line_segment_count;
}

static void psimp__simplify_write_back(psimp_partition *p, const double *L, const double *P)
{
    size_t i;
    for (i = 0; i < p->line_count; ++i) p->lines[i].line = psimp__simplify_L(L + 3 * i);
    for (i = 0; i < p->vertex_count; ++i) { p->vertices[i].x = P[2 * i]; p->vertices[i].y = P[2 * i + 1]; }
}

/* One outer round: descent, then reductions (again with the held lines put back when the
 * rebuild is invalid). *reduced tells whether the partition changed combinatorially. */
static psimp_result psimp__simplify_round(psimp_partition *p, const psimp__simplify_params *pr,
                                          psimp_simplify_stats *st, int *reduced, double *energy,
                                          unsigned char *hold, unsigned char *keepv, size_t *held, int first,
                                          int local, int collinear)
{
    psimp__simplify_work w;
    psimp_partition q;
    double *snapL = NULL, *snapP = NULL;
    unsigned char *relock_l = NULL, *relock_v = NULL; /* see psimp__simplify_reductions */
    psimp_result r;
    size_t li;
    int built = 0;
    *reduced = 0;
    memset(&q, 0, sizeof(q));
    if ((r = psimp__simplify_work_init(p, pr, &w, 1)) != PSIMP_OK) goto done;
    w.hold = hold;
    /* hold[i]: bit 1 = held still (near spots a rebuild broke, until a round reduces), bit 2 = a
     * line of the input's right angles (set in the first round), bit 3 = a line of the last
     * reductions, bit 5 = a line whose near-collinear merge broke a rebuild (lockc; dropped
     * below when the line moves); bits 2, 3 and 5 are carried by the rebuilds */
    if ((r = psimp__simplify_fix_directions(p, &w, first || !hold ? NULL : hold)) != PSIMP_OK) goto done;
    if (first && hold)
        for (li = 0; li < w.nl; ++li) hold[li] = (unsigned char)(hold[li] | (w.fixdir[li] ? 2 : 0));
    /* hold bit 3: lines of the last reductions (psimp__simplify_activate) */
    if (hold && local && !collinear && (r = psimp__simplify_activate(p, &w, hold)) != PSIMP_OK) goto done;
    if (hold) for (li = 0; li < w.nl; ++li) hold[li] = (unsigned char)(hold[li] & ~4);
    snapL = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nl, 3 * sizeof(double)));
    snapP = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nv, 2 * sizeof(double)));
    if ((w.nl && !snapL) || (w.nv && !snapP)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    memcpy(snapL, w.L, w.nl * 3 * sizeof(double));
    memcpy(snapP, w.P, w.nv * 2 * sizeof(double));
    if (collinear) { /* the end pass: its merges only, no descent */
        *energy = psimp__simplify_eval(pr, &w, w.L, NULL);
        *held = 0;
        r = psimp__simplify_reductions(p, &w, pr, 1, &q, st, &built, hold, keepv, held, NULL, NULL);
        if (r == PSIMP_OK && built > 0) { psimp__simplify_adopt(p, &q); *reduced = 1; }
        goto done;
    }
    psimp__simplify_descend(p, pr, &w, st);
    psimp__simplify_write_back(p, w.L, w.P);
    /* Near-collinear merges that broke a rebuild stay out while their lines stay put: in local
     * rounds most lines do not move, and the same merges were decided, rebuilt and locked out
     * again every round (3 to 8 rebuilds a round on the 160-building bench scene). Measured
     * against forgetting them each round: 48 160-building scenes 81,348 -> 80,775 polygons out,
     * 8 500-building scenes 42,497 -> 42,222, the 31k scene 18,514 -> 18,350 in 25 rounds
     * instead of 36; time the same on the first two, 15% less on the last. */
    if (hold)
        for (li = 0; li < w.nl; ++li)
            if ((hold[li] & 16) && memcmp(w.L + 3 * li, snapL + 3 * li, 3 * sizeof(double)) != 0)
                hold[li] = (unsigned char)(hold[li] & ~16);
    *energy = psimp__simplify_eval(pr, &w, w.L, NULL);
    *held = 0;
    relock_l = PSIMP__CAST(unsigned char *, psimp__calloc_array(w.ctx, w.nl + 1, 1));
    relock_v = PSIMP__CAST(unsigned char *, psimp__calloc_array(w.ctx, w.nv + 1, 1));
    if (!relock_l || !relock_v) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    r = psimp__simplify_reductions(p, &w, pr, 0, &q, st, &built, hold, keepv, held, relock_l, relock_v);
    if (r == PSIMP_OK && built < 0) st->rejected_rounds++;
    if (r == PSIMP_OK && built < 0 && hold) {
        /* rather than undo the whole round for a few spots: put the held lines back where the
         * round began (and, as in a step, any line whose neighbourhood that breaks), then
         * reduce again around them, from the locks the first call's retries ended with (the
         * lines away from the held ones are where they were, so are their merges' problems).
         * Once a second call with the eta triplets only came first; over 13 scenes
         * it never made a valid rebuild where the first call had not (71 tries), only other
         * lines held. Measured against it and no starting locks (bench city, default options):
         * 48 scenes of 160 buildings 80,775 polygons out both, 24.8 s to 23.9 s; 8 of 500 42,222
         * to 42,661 (rounding-only changes move such sums by 2%: the simplification is chaotic),
         * 20.0 s to 15.8 s; 1,750 buildings 18,350 to 18,325, 12.9 s to 12.6 s; the bench scene
         * 572 to 467 ms. */
        size_t i, n = 0;
        memcpy(w.L0, snapL, w.nl * 3 * sizeof(double)); /* "back" now means where the round began */
        if (++w.stamp == 0) { memset(w.lstamp, 0, w.nl * sizeof(unsigned)); w.stamp = 1; }
        for (i = 0; i < w.nl; ++i) {
            w.cur[i] = memcmp(w.L + 3 * i, snapL + 3 * i, 3 * sizeof(double)) != 0 ? 1.0 : 0.0;
            if (!(hold[i] & 1)) continue;
            w.cur[i] = 0.0;
            psimp__simplify_apply(&w, i);
            w.lstamp[i] = w.stamp; w.clist2[n++] = (psimp_index)i;
        }
        w.nm = 0;
        psimp__simplify_project_local(p, &w, w.clist2, &n);
        psimp__simplify_guard_local(p, &w, pr->fuse_p, w.clist2, n);
        psimp__simplify_settle(p, pr, &w, 2.0);
        psimp__simplify_positions(p, &w);
        psimp__simplify_write_back(p, w.L, w.P);
        r = psimp__simplify_reductions(p, &w, pr, 0, &q, st, &built, hold, keepv, held, relock_l, relock_v);
    }
    if (r != PSIMP_OK) goto done;
    if (built > 0) {
        psimp__simplify_adopt(p, &q);
        *reduced = 1;
    } else if ((r = psimp_partition_check(p, PSIMP_SIMPLIFY_TOLERANCE, NULL)) != PSIMP_OK) {
        psimp__simplify_write_back(p, snapL, snapP); /* the descent alone left it invalid: undo */
        if (r != PSIMP_ERR_OUT_OF_MEMORY) r = PSIMP_OK;
    }
done:
    if (r != PSIMP_OK && snapL && snapP) psimp__simplify_write_back(p, snapL, snapP);
    psimp__free(w.ctx, snapL, w.nl * 3 * sizeof(double));
    psimp__free(w.ctx, snapP, w.nv * 2 * sizeof(double));
    psimp__free(w.ctx, relock_l, w.nl + 1);
    psimp__free(w.ctx, relock_v, w.nv + 1);
    psimp__simplify_work_free(&w);
    return r;
}

/* ---- last pass: exact right angles (beyond the paper) ---------------------- */

/* The guarded descent can leave a near-right angle short of exact: a line next to an edge that
 * closed is held where it was. This pass groups lines that meet at vertices within alpha_max of
 * 90 degrees (union-find over those pairs; box lines excluded: their direction is arbitrary),
 * picks per group the direction (mod 90 degrees) carried by the most fidelity weight among lines
 * that already agree exactly, and turns the other lines of the group onto it about the centre of
 * their segments. Lines through two fused points or more keep their direction (the points fix
 * it) and count with a large weight. As in a descent step, a line whose turn would break the
 * partition stays put, and the pass is kept only if the whole partition stays valid.
 * *snapped: the lines turned. */
typedef struct psimp__simplify_sq { psimp_index g, i; double a; } psimp__simplify_sq;

static int psimp__simplify_cmp_sq(const void *x, const void *y, void *ctx)
{
    const psimp__simplify_sq *p = (const psimp__simplify_sq *)x, *q = (const psimp__simplify_sq *)y;
    (void)ctx;
    if (p->g != q->g) return p->g < q->g ? -1 : 1;
    if (p->a != q->a) return p->a < q->a ? -1 : 1;
    return p->i < q->i ? -1 : (p->i > q->i ? 1 : 0);
}

static psimp_result psimp__simplify_square(psimp_partition *p, const psimp__simplify_params *pr, size_t *snapped)
{
    psimp__simplify_work w;
    psimp_index *par = NULL;
    double *ang = NULL, *wt = NULL, *best = NULL, *bestw = NULL;
    size_t i, k;
    psimp_result r;
    const double quarter = 0.5 * 3.14159265358979323846;
    const double sqtol = sin(1e-4 * 3.14159265358979323846 / 180.0); /* orthogonal_pairs' test */
    *snapped = 0;
    if ((r = psimp__simplify_work_init(p, pr, &w, 1)) != PSIMP_OK) goto done;
    par = PSIMP__CAST(psimp_index *, psimp__alloc_array(w.ctx, w.nl ? w.nl : 1, sizeof(psimp_index)));
    ang = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nl ? w.nl : 1, sizeof(double)));
    wt = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nl ? w.nl : 1, sizeof(double)));
    best = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nl ? w.nl : 1, sizeof(double)));
    bestw = PSIMP__CAST(double *, psimp__calloc_array(w.ctx, w.nl ? w.nl : 1, sizeof(double)));
    if (!par || !ang || !wt || !best || !bestw) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    if ((r = psimp__simplify_fix_directions(p, &w, NULL)) != PSIMP_OK) goto done;
    for (i = 0; i < w.nl; ++i) {
        size_t extra = w.xl_first[i + 1] - w.xl_first[i] + (w.fixdir[i] ? 2 : 0);
        par[i] = (psimp_index)i;
        /* direction of the normal mod 90 degrees, in [0, pi/2) */
        ang[i] = fmod(atan2(w.L[3 * i + 1], w.L[3 * i]) + 4.0 * quarter, quarter);
        if (!(ang[i] >= 0.0 && ang[i] < quarter)) ang[i] = 0.0;
        wt[i] = (extra >= 2 ? 1e9 : 1.0) * w.M[6 * i + 5];
    }
    for (k = 0; k < w.npair; ++k) {
        psimp_index a = w.pair[2 * k], b = w.pair[2 * k + 1], ra, rb;
        double d = fabs(w.L[3 * a] * w.L[3 * b] + w.L[3 * a + 1] * w.L[3 * b + 1]);
        if (p->lines[a].is_boundary || p->lines[b].is_boundary || !(d < pr->sin_amax)) continue;
        ra = psimp__simplify_find(par, a); rb = psimp__simplify_find(par, b);
        if (ra != rb) par[ra < rb ? rb : ra] = ra < rb ? ra : rb;
    }
    /* per group: the exactly agreeing direction with the most weight (lines sorted by group,
     * then direction; runs of equal direction summed) */
    {
        psimp__simplify_sq *e = PSIMP__CAST(psimp__simplify_sq *, psimp__alloc_array(w.ctx, w.nl ? w.nl : 1, sizeof(psimp__simplify_sq)));
        size_t n = 0, a, b;
        if (!e) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
        for (i = 0; i < w.nl; ++i)
            if (!p->lines[i].is_boundary) {
                e[n].g = psimp__simplify_find(par, (psimp_index)i); e[n].i = (psimp_index)i; e[n].a = ang[i];
                ++n;
            }
        r = psimp__sort(w.ctx, e, n, sizeof(*e), psimp__simplify_cmp_sq, NULL);
        for (a = 0; a < n && r == PSIMP_OK; a = b) {
            double sum = 0.0;
            for (b = a; b < n && e[b].g == e[a].g && e[b].a - e[a].a < sqtol; ++b) sum += wt[e[b].i];
            if (sum > bestw[e[a].g]) { bestw[e[a].g] = sum; best[e[a].g] = e[a].a; }
        }
        psimp__free(w.ctx, e, (w.nl ? w.nl : 1) * sizeof(psimp__simplify_sq));
        if (r != PSIMP_OK) goto done;
    }
    memcpy(w.L0, w.L, w.nl * 3 * sizeof(double));
    for (i = 0; i < w.nl; ++i) { w.step[i] = 0.0; w.cur[i] = 0.0; }
    for (i = 0; i < w.nl; ++i) {
        psimp_index g = psimp__simplify_find(par, (psimp_index)i);
        const double *m = w.M + 6 * i;
        double *l = w.L + 3 * i, dlt, cs, sn, na, nb, cx, cy, off;
        if (p->lines[i].is_boundary) continue;
        if (w.xl_first[i + 1] - w.xl_first[i] >= 2 || w.fixdir[i] || !(bestw[g] > 0.0)) continue;
        dlt = best[g] - ang[i];
        if (dlt > 0.5 * quarter) dlt -= quarter;
        if (dlt < -0.5 * quarter) dlt += quarter;
        if (fabs(dlt) < 1e-15 || !(fabs(dlt) < asin(pr->sin_amax))) continue;
        cs = cos(dlt); sn = sin(dlt);
        cx = m[2] / m[5]; cy = m[4] / m[5];
        off = l[0] * cx + l[1] * cy + l[2];
        na = cs * l[0] - sn * l[1]; nb = sn * l[0] + cs * l[1];
        l[0] = na; l[1] = nb; l[2] = off - na * cx - nb * cy;
        w.step[i] = 1.0; w.cur[i] = 1.0;
        ++*snapped;
    }
    if (*snapped == 0) goto done;
    psimp__simplify_project(p, &w);
    w.nm = 0;
    psimp__simplify_guard(p, &w, pr->fuse_p);
    *snapped -= psimp__simplify_settle(p, pr, &w, 2.0); /* a turn that breaks something: none */
    psimp__simplify_positions(p, &w);
    {
        double *keepL = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nl ? w.nl : 1, 3 * sizeof(double)));
        double *keepP = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nv ? w.nv : 1, 2 * sizeof(double)));
        if (!keepL || !keepP) {
            r = PSIMP_ERR_OUT_OF_MEMORY;
        } else {
            for (i = 0; i < w.nl; ++i) { keepL[3 * i] = p->lines[i].line.a; keepL[3 * i + 1] = p->lines[i].line.b; keepL[3 * i + 2] = p->lines[i].line.c; }
            for (i = 0; i < w.nv; ++i) { keepP[2 * i] = p->vertices[i].x; keepP[2 * i + 1] = p->vertices[i].y; }
            psimp__simplify_write_back(p, w.L, w.P);
            r = psimp_partition_check(p, PSIMP_SIMPLIFY_TOLERANCE, NULL);
            if (r != PSIMP_OK) { /* not valid everywhere: the pass is dropped */
                psimp__simplify_write_back(p, keepL, keepP);
                *snapped = 0;
                if (r != PSIMP_ERR_OUT_OF_MEMORY) r = PSIMP_OK;
            }
        }
        psimp__free(w.ctx, keepL, (w.nl ? w.nl : 1) * 3 * sizeof(double));
        psimp__free(w.ctx, keepP, (w.nv ? w.nv : 1) * 2 * sizeof(double));
    }
done:
    psimp__free(w.ctx, par, (w.nl ? w.nl : 1) * sizeof(psimp_index));
    psimp__free(w.ctx, ang, (w.nl ? w.nl : 1) * sizeof(double));
    psimp__free(w.ctx, wt, (w.nl ? w.nl : 1) * sizeof(double));
    psimp__free(w.ctx, best, (w.nl ? w.nl : 1) * sizeof(double));
    psimp__free(w.ctx, bestw, (w.nl ? w.nl : 1) * sizeof(double));
    psimp__simplify_work_free(&w);
    return r;
}

PSIMP_API psimp_result psimp_simplify(psimp_partition *p, const psimp_simplify_options *opt,
                                      psimp_simplify_stats *out_stats)
{
    psimp_simplify_options d = psimp_simplify_options_default();
    psimp__simplify_params pr;
    psimp_simplify_stats st;
    psimp_result r;
    double s2, e = 0.0;
    int round, reduced = 1, holds = 0, whole = 1, collinear = 0, ends = 0;
    size_t held = 0, hold_n, keep_n;
    unsigned char *hold, *keepv;
    psimp__simplify_params slow;
    const psimp__simplify_params *cur = &pr;
    memset(&st, 0, sizeof(st));
    if (out_stats) *out_stats = st;
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!opt) opt = &d;
    if ((r = psimp__simplify_params_make(opt, p, &pr)) != PSIMP_OK) return r;
    r = psimp_partition_check(p, 1e-6, NULL);
    if (r != PSIMP_OK) return r == PSIMP_ERR_OUT_OF_MEMORY ? r : PSIMP_ERR_INVALID_ARGUMENT;
    s2 = p->frame.scale * p->frame.scale;
    st.lines_in = p->line_count; st.vertices_in = p->vertex_count; st.faces_in = p->face_count;
    if ((r = psimp_simplify_energy(p, opt, &e, NULL)) != PSIMP_OK) return r;
    st.energy_before = e * s2;
    hold_n = p->line_count;
    keep_n = p->vertex_count;
    /* lines held still and vertices locked after an undone round, until a round reduces */
    hold = PSIMP__CAST(unsigned char *, psimp__calloc_array(p->alloc_ctx, hold_n ? hold_n : 1, 1));
    keepv = PSIMP__CAST(unsigned char *, psimp__calloc_array(p->alloc_ctx, keep_n ? keep_n : 1, 1));
    if (!hold || !keepv) {
        psimp__free(p->alloc_ctx, hold, hold_n ? hold_n : 1);
        psimp__free(p->alloc_ctx, keepv, keep_n ? keep_n : 1);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    slow = pr;
    slow.r = sqrt(pr.r);
    for (round = 1; round <= pr.max_rounds; ++round) {
        /* whole descents: the first round and the first at the slower schedule; local after */
        if ((r = psimp__simplify_round(p, cur, &st, &reduced, &e, hold, keepv, &held, round == 1, !whole,
                                       collinear)) != PSIMP_OK)
            break;
        whole = 0;
        st.iterations = round;
        /* a round undone with new lines held still is retried without them moving (a few times in
         * a row at most); a reduced round renumbers the lines and releases them all */
        if (reduced) {
            holds = 0;
        } else if (held > 0 && holds < 6) {
            ++holds;
            reduced = 1;
        }
        if (opt->callback && opt->callback(opt->callback_user, round, e * s2, p->line_count, p->vertex_count,
                                           p->face_count, p)) { r = PSIMP_ERR_CANCELLED; break; }
        if (opt->progress && opt->progress(opt->progress_user, "simplify", (double)round / pr.max_rounds)) {
            r = PSIMP_ERR_CANCELLED;
            break;
        }
        /* Algorithm 1 ends when a whole descent, alpha0 down to alpha_min, is followed by no
         * reduction. Ours then goes on with a slower schedule (r^(1/2)) until that too reduces
         * nothing: it lets the coupled L1 terms of orthogonality and concurrency settle exactly. */
        if (!reduced) {
            if (cur == &slow && (collinear || ends == PSIMP__SIMPLIFY_END_PASSES)) break;
            if (cur == &slow) { collinear = 1; ++ends; continue; } /* the end pass, then local rounds again */
            cur = &slow;
            whole = 1;
        }
        collinear = 0;
    }
    if (r == PSIMP_OK && pr.lambda2 > 0.0) r = psimp__simplify_square(p, &pr, &st.squared_lines);
    if (r == PSIMP_OK || r == PSIMP_ERR_CANCELLED) {
        psimp_result re = psimp_simplify_energy(p, opt, &e, NULL);
        if (re == PSIMP_OK) st.energy_after = e * s2;
        else if (r == PSIMP_OK) r = re;
    }
    st.lines_out = p->line_count; st.vertices_out = p->vertex_count; st.faces_out = p->face_count;
    if (out_stats) *out_stats = st;
    psimp__free(p->alloc_ctx, hold, hold_n ? hold_n : 1);
    psimp__free(p->alloc_ctx, keepv, keep_n ? keep_n : 1);
    return r;
}

/* =========================================================================
 * >>io   PLY, OBJ, XYZ, LAS readers and writers; segment text files    [impl]
 * =========================================================================
 * Every reader pulls bytes from a psimp__io_src: a window over a memory buffer, or over a FILE
 * refilled in 1 MiB chunks (grown only to hold one line or token, so lines of any length work).
 * Header counts are checked against the bytes that remain before anything is reserved; when the
 * size is unknown (a pipe) arrays grow by doubling, so memory stays proportional to the input.
 * Numbers: Clinger's fast path (integer mantissa <= 2^53, |exp10| <= 22: one correctly rounded
 * operation) else strtod on a copy with the C library's current decimal point (probed with
 * strtod itself, so no <locale.h>), so that setlocale() in the host program does not break
 * parsing. Binary PLY vertices with fixed-size rows (no list property; any types, either byte
 * order) are converted a window at a time, column by column (x y z of one float type in one
 * pass); rows with lists go through one generic loader per value. */
#include <stdarg.h>

/* The decimal point strtod expects under the current locale: '.' or, where "0.5" does not parse
 * whole, ','. (Locales with other decimal points are not known to exist in practice.) */
static char psimp__io_decimal_point(void)
{
    static const char probe[] = "0.5";
    char *end = NULL;
    double v = strtod(probe, &end);
    return (end == probe + 3 && v == 0.5) ? '.' : ',';
}

#ifndef PSIMP__IO_CHUNK /* private; the tests and fuzzers shrink it to stress the refills */
#define PSIMP__IO_CHUNK ((size_t)1 << 20)
#endif

/* Large outputs (>= 32 MiB, e.g. 10 M points) spend most of their read time in first-touch page
 * faults on VMs. The header includes only the C library, so the platform hint is the user's:
 * define POLYSIMP_ADVISE_LARGE(ptr, bytes) in the implementation file, for example on Linux to
 * madvise((void *)aligned_ptr, bytes, MADV_HUGEPAGE) (bench/bench_io.c shows how); the default
 * does nothing. It is called on the page-aligned interior of each large output block. With glibc,
 * GLIBC_TUNABLES=glibc.malloc.hugetlb=1 in the environment has the same effect without the hint. */
PSIMP__MAYBE_UNUSED static void psimp__io_hint_huge(void *p, size_t bytes)
{
#ifdef POLYSIMP_ADVISE_LARGE
    if (p && bytes >= ((size_t)32 << 20)) {
        uintptr_t a = ((uintptr_t)p + 4095u) & ~(uintptr_t)4095u;
        uintptr_t e = ((uintptr_t)p + bytes) & ~(uintptr_t)4095u;
        if (e > a) POLYSIMP_ADVISE_LARGE((void *)a, (size_t)(e - a));
    }
#else
    (void)p;
    (void)bytes;
#endif
}

/* ---- diagnostics: a tiny formatter (no stdio needed): %s, %z size_t, %d int, %t token (quoted) ---- */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_fail(psimp_diag *diag, psimp_result r, size_t line, size_t off,
                                   const char *fmt, ...)
{
    char buf[256];
    size_t n = 0;
    va_list ap;
    if (!diag) return r;
    va_start(ap, fmt);
    for (; *fmt && n < sizeof(buf) - 1; ++fmt) {
        char num[24];
        const char *s = num;
        size_t slen = 0, k;
        if (*fmt != '%' || !fmt[1]) { buf[n++] = *fmt; continue; }
        ++fmt;
        if (*fmt == 's') {
            s = va_arg(ap, const char *);
            if (!s) s = "(null)";
            slen = strlen(s);
        } else if (*fmt == 'z' || *fmt == 'd') {
            unsigned long long v;
            int neg = 0, i = (int)sizeof(num);
            if (*fmt == 'z') v = (unsigned long long)va_arg(ap, size_t);
            else {
                int d = va_arg(ap, int);
                neg = d < 0;
                v = neg ? (unsigned long long)(-(long long)d) : (unsigned long long)d;
            }
            do { num[--i] = (char)('0' + (int)(v % 10u)); v /= 10u; } while (v);
            if (neg) num[--i] = '-';
            s = num + i;
            slen = sizeof(num) - (size_t)i;
        } else if (*fmt == 't') { /* (const char *, size_t): quoted, shortened, printable */
            const char *t = va_arg(ap, const char *);
            size_t tn = va_arg(ap, size_t);
            size_t lim = tn > 40 ? 37 : tn;
            buf[n++] = '\'';
            for (k = 0; k < lim && n < sizeof(buf) - 1; ++k) {
                unsigned char c = (unsigned char)t[k];
                buf[n++] = (c >= 32 && c < 127) ? (char)c : '?';
            }
            s = tn > lim ? "...'" : "'";
            slen = strlen(s);
        } else { buf[n++] = *fmt; continue; }
        for (k = 0; k < slen && n < sizeof(buf) - 1; ++k) buf[n++] = s[k];
    }
    va_end(ap);
    buf[n] = '\0';
    psimp__diag_set(diag, line, off, buf);
    return r;
}

PSIMP__MAYBE_UNUSED static void psimp__io_diag_reset(psimp_diag *diag)
{
    if (diag) memset(diag, 0, sizeof(*diag));
}

/* ---- numbers ---- */
static const double psimp__io_pow10[23] = {
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

PSIMP__MAYBE_UNUSED static int psimp__io_ieq(const char *s, size_t n, const char *word)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        char c = s[i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (!word[i] || c != word[i]) return 0;
    }
    return word[n] == '\0';
}

/* Parses a whole token as a decimal number. Returns 1 (finite, *out set), 0 (not a number),
 * -1 (NaN, inf or overflow). Hex floats are not numbers here. */
PSIMP__MAYBE_UNUSED static int psimp__io_parse_double(const char *s, size_t n, double *out)
{
    size_t i = 0, t;
    int neg = 0, inexact = 0, digits = 0, exp_neg = 0;
    uint64_t mant = 0;
    long e = 0, ex = 0;
    char buf[512];
    char *end;
    double v;
    if (n && (s[0] == '+' || s[0] == '-')) { neg = s[0] == '-'; i = 1; }
    if (psimp__io_ieq(s + i, n - i, "inf") || psimp__io_ieq(s + i, n - i, "infinity") ||
        psimp__io_ieq(s + i, n - i, "nan")) return -1;
    if (n - i >= 4 && psimp__io_ieq(s + i, 4, "nan(") && s[n - 1] == ')') return -1;
    for (; i < n && s[i] >= '0' && s[i] <= '9'; ++i, ++digits) {
        if (mant < 100000000000000000ull) mant = mant * 10u + (uint64_t)(s[i] - '0');
        else { ++e; inexact |= s[i] != '0'; }
    }
    if (i < n && s[i] == '.') {
        for (++i; i < n && s[i] >= '0' && s[i] <= '9'; ++i, ++digits) {
            if (mant < 100000000000000000ull) { mant = mant * 10u + (uint64_t)(s[i] - '0'); --e; }
            else inexact |= s[i] != '0';
        }
    }
    if (!digits) return 0;
    if (i < n && (s[i] == 'e' || s[i] == 'E')) {
        ++i;
        if (i < n && (s[i] == '+' || s[i] == '-')) { exp_neg = s[i] == '-'; ++i; }
        if (i >= n || s[i] < '0' || s[i] > '9') return 0;
        for (; i < n && s[i] >= '0' && s[i] <= '9'; ++i)
            if (ex < 100000) ex = ex * 10 + (s[i] - '0');
        e += exp_neg ? -ex : ex;
    }
    if (i != n) return 0;
    if (mant == 0 && !inexact) { *out = neg ? -0.0 : 0.0; return 1; }
    if (!inexact && mant <= ((uint64_t)1 << 53) && e >= -22 && e <= 22) {
        v = (double)mant; /* exact, then one correctly rounded operation (Clinger) */
        v = e < 0 ? v / psimp__io_pow10[-e] : v * psimp__io_pow10[e];
        *out = neg ? -v : v;
        return 1;
    }
    if (n >= sizeof(buf)) return 0; /* a valid number this long is not worth a heap copy */
    {
        char dp = psimp__io_decimal_point();
        for (t = 0; t < n; ++t) buf[t] = (s[t] == '.') ? dp : s[t];
        buf[n] = '\0';
    }
    v = strtod(buf, &end);
    if (end != buf + n) return 0;
    if (!psimp__isfinite(v)) return -1;
    *out = v;
    return 1;
}

/* Parses a whole token as a decimal integer; 0 on garbage or overflow of long long. */
PSIMP__MAYBE_UNUSED static int psimp__io_parse_ll(const char *s, size_t n, long long *out)
{
    size_t i = 0;
    int neg = 0;
    unsigned long long v = 0;
    if (n && (s[0] == '+' || s[0] == '-')) { neg = s[0] == '-'; i = 1; }
    if (i >= n) return 0;
    for (; i < n; ++i) {
        if (s[i] < '0' || s[i] > '9') return 0;
        if (v > (9223372036854775807ull - 9u) / 10u) return 0;
        v = v * 10u + (unsigned long long)(s[i] - '0');
    }
    *out = neg ? -(long long)v : (long long)v;
    return 1;
}

/* ---- byte source: memory or FILE, with a sliding window ---- */
typedef struct psimp__io_src {
    const unsigned char *p; /* window */
    size_t len, pos;        /* valid bytes in the window, read position in it */
    size_t base;            /* absolute offset of p[0] */
    size_t total;           /* total size when known, else SIZE_MAX */
    int eof;
    psimp_result err;       /* OUT_OF_MEMORY or IO once a refill failed */
    size_t line;            /* text readers: 1-based line of pos */
    void *ctx;
#ifndef POLYSIMP_NO_STDIO
    FILE *f;
    unsigned char *buf;
    size_t cap;
#endif
} psimp__io_src;

/* The window of an empty source, so that s->p is never NULL (no arithmetic on NULL). */
static const unsigned char psimp__io_empty[1] = {0};

PSIMP__MAYBE_UNUSED static void psimp__io_src_memory(psimp__io_src *s, const void *data, size_t size, void *ctx)
{
    memset(s, 0, sizeof(*s));
    s->p = data ? PSIMP__CAST(const unsigned char *, data) : psimp__io_empty;
    s->len = data ? size : 0;
    s->total = s->len;
    s->eof = 1;
    s->line = 1;
    s->ctx = ctx;
}

PSIMP__MAYBE_UNUSED static size_t psimp__io_offset(const psimp__io_src *s) { return s->base + s->pos; }
/* Bytes left in the input; SIZE_MAX when unknown. */
PSIMP__MAYBE_UNUSED static size_t psimp__io_remaining(const psimp__io_src *s)
{
    return s->total == SIZE_MAX ? SIZE_MAX : s->total - psimp__io_offset(s);
}

/* Makes at least `need` bytes available from pos. Returns 1, or 0 at end of input (s->err set
 * when the cause is a failed allocation or read). */
PSIMP__MAYBE_UNUSED static int psimp__io_fill(psimp__io_src *s, size_t need)
{
    if (s->len - s->pos >= need) return 1;
#ifndef POLYSIMP_NO_STDIO
    if (s->f && !s->eof && !s->err) {
        size_t keep = s->len - s->pos;
        if (need > s->cap) {
            size_t ncap = s->cap ? s->cap : PSIMP__IO_CHUNK;
            unsigned char *nb;
            while (ncap < need) {
                if (ncap > SIZE_MAX / 2) { ncap = need; break; }
                ncap *= 2;
            }
            nb = PSIMP__CAST(unsigned char *, psimp__alloc(s->ctx, ncap));
            if (!nb) { s->err = PSIMP_ERR_OUT_OF_MEMORY; return 0; }
            if (keep) memcpy(nb, s->p + s->pos, keep);
            psimp__free(s->ctx, s->buf, s->cap);
            s->buf = nb;
            s->cap = ncap;
        } else if (keep && s->pos) {
            memmove(s->buf, s->p + s->pos, keep);
        }
        s->base += s->pos;
        s->p = s->buf;
        s->pos = 0;
        s->len = keep;
        while (s->len < s->cap) {
            size_t got = fread(s->buf + s->len, 1, s->cap - s->len, s->f);
            s->len += got;
            if (got == 0) {
                if (ferror(s->f)) s->err = PSIMP_ERR_IO;
                s->eof = 1;
                break;
            }
            if (s->len >= need) break;
        }
        return s->len - s->pos >= need;
    }
#endif
    return 0;
}

/* Next text line (without its '\n'); 0 at the end of input. Advances s->line past it. */
PSIMP__MAYBE_UNUSED static int psimp__io_next_line(psimp__io_src *s, const char **line, size_t *n)
{
    size_t scanned = 0;
    for (;;) {
        const unsigned char *start = s->p + s->pos;
        size_t avail = s->len - s->pos;
        const unsigned char *nl = avail > scanned
            ? PSIMP__CAST(const unsigned char *, memchr(start + scanned, '\n', avail - scanned)) : NULL;
        if (nl) {
            *line = PSIMP__CAST(const char *, (const void *)start);
            *n = (size_t)(nl - start);
            s->pos += *n + 1;
            return 1;
        }
        scanned = avail;
        if (!psimp__io_fill(s, avail + 1)) {
            if (s->err || s->len == s->pos) return 0;
            *line = PSIMP__CAST(const char *, (const void *)(s->p + s->pos));
            *n = s->len - s->pos;
            s->pos = s->len;
            return 1;
        }
    }
}

PSIMP__MAYBE_UNUSED static int psimp__io_is_space(int c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/* Next whitespace-separated token of a line [*p, end); stops at '#' when hash_comments. */
PSIMP__MAYBE_UNUSED static int psimp__io_line_token(const char **p, const char *end, int hash_comments,
                                const char **tok, size_t *n)
{
    const char *q = *p;
    while (q < end && psimp__io_is_space((unsigned char)*q)) ++q;
    if (q >= end || (hash_comments && *q == '#')) { *p = end; return 0; }
    *tok = q;
    while (q < end && !psimp__io_is_space((unsigned char)*q) && !(hash_comments && *q == '#')) ++q;
    *n = (size_t)(q - *tok);
    *p = q;
    return 1;
}

/* Strips a UTF-8 byte order mark at the start of the input. */
PSIMP__MAYBE_UNUSED static void psimp__io_skip_bom(psimp__io_src *s)
{
    if (psimp__io_fill(s, 3) && s->p[s->pos] == 0xEF && s->p[s->pos + 1] == 0xBB &&
        s->p[s->pos + 2] == 0xBF)
        s->pos += 3;
}

/* Shrinks a block from old_bytes to new_bytes (frees it when new_bytes is 0). */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_shrink(void *ctx, void **p, size_t old_bytes, size_t new_bytes)
{
    void *q;
    if (old_bytes == new_bytes) return PSIMP_OK;
    if (new_bytes == 0) { psimp__free(ctx, *p, old_bytes); *p = NULL; return PSIMP_OK; }
    q = psimp__realloc(ctx, *p, old_bytes, new_bytes);
    if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
    *p = q;
    return PSIMP_OK;
}

/* ---- segment text ---- */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_segments_run(psimp__io_src *s, psimp_segment2 **out, size_t *out_count,
                                           psimp_diag *diag)
{
    psimp_segment2 *segs = NULL;
    size_t count = 0, cap = 0, lineno = 0;
    psimp_result r = PSIMP_OK;
    const char *line, *p, *end, *tok = NULL;
    size_t n, tn, off0 = 0;
    psimp__io_skip_bom(s);
    for (;;) {
        double v[4];
        int k = 0;
        off0 = psimp__io_offset(s); /* diag->byte_offset: the offending number, else the line */
        if (!psimp__io_next_line(s, &line, &n)) break;
        ++lineno;
        p = line;
        end = line + n;
        while (psimp__io_line_token(&p, end, 1, &tok, &tn)) {
            double d = 0.0;
            int ok = psimp__io_parse_double(tok, tn, &d);
            if (ok == 0) {
                r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0 + (size_t)(tok - line),
                                   "segments line %z: %t is not a number", lineno, tok, tn);
                goto fail;
            }
            if (ok < 0) {
                r = psimp__io_fail(diag, PSIMP_ERR_NONFINITE, lineno, off0 + (size_t)(tok - line),
                                   "segments line %z: %t is NaN, infinite or too large", lineno, tok, tn);
                goto fail;
            }
            if (k == 4) {
                r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0 + (size_t)(tok - line),
                                   "segments line %z: more than 4 numbers (expected x0 y0 x1 y1)", lineno);
                goto fail;
            }
            v[k++] = d;
        }
        if (k == 0) continue;
        if (k != 4) {
            r = psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0,
                               "segments line %z: %d numbers, expected 4 (x0 y0 x1 y1)", lineno, k);
            goto fail;
        }
        r = PSIMP__GROW(s->ctx, segs, cap, count + 1);
        if (r != PSIMP_OK) goto fail;
        segs[count].x0 = v[0]; segs[count].y0 = v[1]; segs[count].x1 = v[2]; segs[count].y1 = v[3];
        ++count;
    }
    if (s->err) {
        r = psimp__io_fail(diag, s->err, lineno, off0, s->err == PSIMP_ERR_IO ? "segments: read failed" : "segments: out of memory");
        goto fail;
    }
    r = psimp__io_shrink(s->ctx, (void **)(void *)&segs, cap * sizeof(*segs), count * sizeof(*segs));
    if (r != PSIMP_OK) goto fail;
    *out = segs;
    *out_count = count;
    return PSIMP_OK;
fail:
    if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE)
        psimp__io_fail(diag, r, lineno, off0, "segments line %z: out of memory", lineno);
    psimp__free(s->ctx, segs, cap * sizeof(*segs));
    return r;
}

PSIMP_API psimp_result psimp_segments_parse_text(const char *text, size_t length, void *alloc_ctx,
                                                 psimp_segment2 **out_segments, size_t *out_count,
                                                 psimp_diag *diag)
{
    psimp__io_src s;
    psimp__io_diag_reset(diag);
    if (out_segments) *out_segments = NULL;
    if (out_count) *out_count = 0;
    if (!out_segments || !out_count || (!text && length))
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "segments: NULL argument");
    psimp__io_src_memory(&s, text, length, alloc_ctx);
    return psimp__io_segments_run(&s, out_segments, out_count, diag);
}

PSIMP_API void psimp_segments_free_array(void *alloc_ctx, psimp_segment2 *segments, size_t count)
{
    psimp__free(alloc_ctx, segments, count * sizeof(*segments));
}

#ifndef POLYSIMP_NO_STDIO
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_src_open(psimp__io_src *s, const char *path, void *ctx, psimp_diag *diag)
{
    long sz;
    memset(s, 0, sizeof(*s));
    s->line = 1;
    s->ctx = ctx;
    s->total = SIZE_MAX;
    if (!path) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL path");
    s->f = fopen(path, "rb");
    if (!s->f) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "cannot open '%s' for reading", path);
    if (fseek(s->f, 0, SEEK_END) == 0 && (sz = ftell(s->f)) >= 0 && fseek(s->f, 0, SEEK_SET) == 0)
        s->total = (size_t)sz;
    else
        clearerr(s->f);
    s->p = psimp__io_empty;
    return PSIMP_OK;
}

PSIMP__MAYBE_UNUSED static void psimp__io_src_close(psimp__io_src *s)
{
    if (s->f) fclose(s->f);
    psimp__free(s->ctx, s->buf, s->cap);
    s->f = NULL;
    s->buf = NULL;
    s->cap = 0;
}

PSIMP_API psimp_result psimp_segments_load_text(const char *path, void *alloc_ctx,
                                                psimp_segment2 **out_segments, size_t *out_count,
                                                psimp_diag *diag)
{
    psimp__io_src s;
    psimp_result r;
    psimp__io_diag_reset(diag);
    if (out_segments) *out_segments = NULL;
    if (out_count) *out_count = 0;
    if (!out_segments || !out_count)
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "segments: NULL argument");
    r = psimp__io_src_open(&s, path, alloc_ctx, diag);
    if (r == PSIMP_OK) r = psimp__io_segments_run(&s, out_segments, out_count, diag);
    psimp__io_src_close(&s);
    return r;
}

/* %.17g, with the locale's decimal point turned back into '.'. buf holds >= 32 chars. */
PSIMP__MAYBE_UNUSED static void psimp__io_fmt_double(char *buf, double v)
{
    char *q;
    char dp = psimp__io_decimal_point();
    snprintf(buf, 32, "%.17g", v);
    if (dp != '.')
        for (q = buf; *q; ++q)
            if (*q == dp) *q = '.';
}

PSIMP_API psimp_result psimp_segments_save_text(const char *path, const psimp_segment2 *segments,
                                                size_t count, psimp_diag *diag)
{
    FILE *f;
    size_t i;
    int bad = 0;
    psimp__io_diag_reset(diag);
    if (!path || (!segments && count))
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "segments: NULL argument");
    for (i = 0; i < count; ++i) {
        const psimp_segment2 *g = segments + i;
        if (!psimp__isfinite(g->x0) || !psimp__isfinite(g->y0) || !psimp__isfinite(g->x1) ||
            !psimp__isfinite(g->y1))
            return psimp__io_fail(diag, PSIMP_ERR_NONFINITE, 0, i, "segment %z has a NaN or infinite coordinate", i);
    }
    f = fopen(path, "wb");
    if (!f) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "cannot open '%s' for writing", path);
    for (i = 0; i < count && !bad; ++i) {
        char a[32], b[32], c[32], d[32];
        psimp__io_fmt_double(a, segments[i].x0);
        psimp__io_fmt_double(b, segments[i].y0);
        psimp__io_fmt_double(c, segments[i].x1);
        psimp__io_fmt_double(d, segments[i].y1);
        bad = fprintf(f, "%s %s %s %s\n", a, b, c, d) < 0;
    }
    bad |= fclose(f) != 0;
    if (bad) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "write to '%s' failed", path);
    return PSIMP_OK;
}
#endif /* POLYSIMP_NO_STDIO */

/* ---- growable outputs: point and mesh builders ---- */
/* Reserves exactly `need` elements (no doubling): used once when the count is known. */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_reserve(void *ctx, void **p, size_t *cap, size_t need, size_t elem)
{
    size_t bytes;
    void *q;
    if (need <= *cap) return PSIMP_OK;
    if (!psimp__size_mul(need, elem, &bytes)) return PSIMP_ERR_TOO_LARGE;
    q = psimp__realloc(ctx, *p, *cap * elem, bytes);
    if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
    psimp__io_hint_huge(q, bytes);
    *p = q;
    *cap = need;
    return PSIMP_OK;
}
#define PSIMP__IO_RESERVE(ctx, arr, cap, need) \
    psimp__io_reserve((ctx), (void **)(void *)&(arr), &(cap), (need), sizeof(*(arr)))

typedef struct psimp__io_pts {
    void *ctx;
    size_t count, skipped;
    int want_normals, want_labels, want_class;
    double *xyz, *nrm;
    int32_t *lab;
    uint8_t *cls;
    size_t cap_xyz, cap_nrm, cap_lab, cap_cls; /* in elements of each array */
} psimp__io_pts;

/* Makes room for `need` points; exact when `exact`, else by doubling. */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_pts_room(psimp__io_pts *b, size_t need, int exact)
{
    psimp_result r;
    size_t n3;
    if (!psimp__size_mul(need, 3, &n3)) return PSIMP_ERR_TOO_LARGE;
    if (exact) {
        r = PSIMP__IO_RESERVE(b->ctx, b->xyz, b->cap_xyz, n3);
        if (r == PSIMP_OK && b->want_normals) r = PSIMP__IO_RESERVE(b->ctx, b->nrm, b->cap_nrm, n3);
        if (r == PSIMP_OK && b->want_labels) r = PSIMP__IO_RESERVE(b->ctx, b->lab, b->cap_lab, need);
        if (r == PSIMP_OK && b->want_class) r = PSIMP__IO_RESERVE(b->ctx, b->cls, b->cap_cls, need);
    } else {
        r = PSIMP__GROW(b->ctx, b->xyz, b->cap_xyz, n3);
        if (r == PSIMP_OK && b->want_normals) r = PSIMP__GROW(b->ctx, b->nrm, b->cap_nrm, n3);
        if (r == PSIMP_OK && b->want_labels) r = PSIMP__GROW(b->ctx, b->lab, b->cap_lab, need);
        if (r == PSIMP_OK && b->want_class) r = PSIMP__GROW(b->ctx, b->cls, b->cap_cls, need);
    }
    return r;
}

PSIMP__MAYBE_UNUSED static void psimp__io_pts_free(psimp__io_pts *b)
{
    psimp__free(b->ctx, b->xyz, b->cap_xyz * sizeof(double));
    psimp__free(b->ctx, b->nrm, b->cap_nrm * sizeof(double));
    psimp__free(b->ctx, b->lab, b->cap_lab * sizeof(int32_t));
    psimp__free(b->ctx, b->cls, b->cap_cls);
    b->xyz = b->nrm = NULL;
    b->lab = NULL;
    b->cls = NULL;
    b->cap_xyz = b->cap_nrm = b->cap_lab = b->cap_cls = 0;
}

/* Shrinks every array to the point count and moves them into `out`. */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_pts_finish(psimp__io_pts *b, psimp_pointcloud *out)
{
    psimp_result r;
    size_t n = b->count;
    r = psimp__io_shrink(b->ctx, (void **)(void *)&b->xyz, b->cap_xyz * sizeof(double), 3 * n * sizeof(double));
    if (r) return r;
    b->cap_xyz = 3 * n;
    if (b->want_normals) {
        r = psimp__io_shrink(b->ctx, (void **)(void *)&b->nrm, b->cap_nrm * sizeof(double), 3 * n * sizeof(double));
        if (r) return r;
        b->cap_nrm = 3 * n;
    }
    if (b->want_labels) {
        r = psimp__io_shrink(b->ctx, (void **)(void *)&b->lab, b->cap_lab * sizeof(int32_t), n * sizeof(int32_t));
        if (r) return r;
        b->cap_lab = n;
    }
    if (b->want_class) {
        r = psimp__io_shrink(b->ctx, (void **)(void *)&b->cls, b->cap_cls, n);
        if (r) return r;
        b->cap_cls = n;
    }
    memset(out, 0, sizeof(*out));
    out->count = n;
    out->xyz = b->xyz;
    out->normals = b->want_normals && n ? b->nrm : NULL;
    out->labels = b->want_labels && n ? b->lab : NULL;
    out->classification = b->want_class && n ? b->cls : NULL;
    out->alloc_ctx = b->ctx;
    memset(b, 0, sizeof(*b));
    return PSIMP_OK;
}

typedef struct psimp__io_msh {
    void *ctx;
    size_t nv, nf, ni, ng, skipped;
    double *pos;
    psimp_index *off, *idx, *fgroup;
    psimp_mesh_group *groups;
    psimp_index *ghash;     /* group name table: group index + 1, 0 = empty */
    size_t cap_pos, cap_off, cap_idx, cap_fg, cap_g, cap_gh;
    psimp_index cur_group; /* OBJ `g` in effect, PSIMP_NONE before the first */
} psimp__io_msh;

PSIMP__MAYBE_UNUSED static void psimp__io_msh_free(psimp__io_msh *m)
{
    psimp__free(m->ctx, m->pos, m->cap_pos * sizeof(double));
    psimp__free(m->ctx, m->off, m->cap_off * sizeof(psimp_index));
    psimp__free(m->ctx, m->idx, m->cap_idx * sizeof(psimp_index));
    psimp__free(m->ctx, m->fgroup, m->cap_fg * sizeof(psimp_index));
    psimp__free(m->ctx, m->groups, m->cap_g * sizeof(psimp_mesh_group));
    psimp__free(m->ctx, m->ghash, m->cap_gh * sizeof(psimp_index));
    m->pos = NULL;
    m->off = m->idx = m->fgroup = m->ghash = NULL;
    m->groups = NULL;
    m->cap_pos = m->cap_off = m->cap_idx = m->cap_fg = m->cap_g = m->cap_gh = 0;
}

/* Appends a face made of the last `k` indices pushed (idx[ni - k .. ni)). */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_msh_close_face(psimp__io_msh *m, size_t k)
{
    psimp_result r;
    if (k < 3) { m->ni -= k; m->skipped++; return PSIMP_OK; }
    if (m->ni > (size_t)0xFFFFFFFEu) return PSIMP_ERR_TOO_LARGE;
    r = PSIMP__GROW(m->ctx, m->off, m->cap_off, m->nf + 2);
    if (r) return r;
    if (m->nf == 0) m->off[0] = 0;
    if (m->ng) {
        r = PSIMP__GROW(m->ctx, m->fgroup, m->cap_fg, m->nf + 1);
        if (r) return r;
        m->fgroup[m->nf] = m->cur_group;
    }
    m->off[m->nf + 1] = (psimp_index)m->ni;
    m->nf++;
    return PSIMP_OK;
}

PSIMP__MAYBE_UNUSED static psimp_result psimp__io_msh_finish(psimp__io_msh *m, psimp_mesh *out)
{
    psimp_result r;
    if (m->nf == 0) { /* no faces: face_offsets still holds the one 0 */
        r = PSIMP__IO_RESERVE(m->ctx, m->off, m->cap_off, 1);
        if (r) return r;
        m->off[0] = 0;
    }
    r = psimp__io_shrink(m->ctx, (void **)(void *)&m->pos, m->cap_pos * sizeof(double), 3 * m->nv * sizeof(double));
    if (r) return r;
    m->cap_pos = 3 * m->nv;
    r = psimp__io_shrink(m->ctx, (void **)(void *)&m->off, m->cap_off * sizeof(psimp_index), (m->nf + 1) * sizeof(psimp_index));
    if (r) return r;
    m->cap_off = m->nf + 1;
    r = psimp__io_shrink(m->ctx, (void **)(void *)&m->idx, m->cap_idx * sizeof(psimp_index), m->ni * sizeof(psimp_index));
    if (r) return r;
    m->cap_idx = m->ni;
    if (m->ng && m->fgroup) {
        r = psimp__io_shrink(m->ctx, (void **)(void *)&m->fgroup, m->cap_fg * sizeof(psimp_index), m->nf * sizeof(psimp_index));
        if (r) return r;
        m->cap_fg = m->nf;
    }
    r = psimp__io_shrink(m->ctx, (void **)(void *)&m->groups, m->cap_g * sizeof(psimp_mesh_group), m->ng * sizeof(psimp_mesh_group));
    if (r) return r;
    m->cap_g = m->ng;
    memset(out, 0, sizeof(*out));
    out->vertex_count = m->nv;
    out->positions = m->pos;
    out->face_count = m->nf;
    out->face_offsets = m->off;
    out->face_indices = m->idx;
    out->face_group = m->fgroup;
    out->group_count = m->ng;
    out->groups = m->groups;
    out->alloc_ctx = m->ctx;
    psimp__free(m->ctx, m->ghash, m->cap_gh * sizeof(psimp_index));
    memset(m, 0, sizeof(*m));
    return PSIMP_OK;
}

static size_t psimp__io_hash(const char *s, size_t n)
{
    uint32_t h = 2166136261u; /* FNV-1a */
    size_t i;
    for (i = 0; i < n; ++i) h = (h ^ (unsigned char)s[i]) * 16777619u;
    return (size_t)h;
}

/* Slot of group name[0..n) in the open-addressing table (an empty slot when absent). */
static size_t psimp__io_msh_slot(const psimp__io_msh *m, const char *name, size_t n)
{
    size_t mask = m->cap_gh - 1, i = psimp__io_hash(name, n) & mask;
    while (m->ghash[i]) {
        const char *g = m->groups[m->ghash[i] - 1].name;
        if (strlen(g) == n && memcmp(g, name, n) == 0) break;
        i = (i + 1) & mask;
    }
    return i;
}

/* Appends a group (no lookup) and indexes it; the table stays at most half full. */
static psimp_result psimp__io_msh_add_group(psimp__io_msh *m, const char *name, size_t n)
{
    psimp_result r;
    psimp_mesh_group *g;
    if (m->ng >= (size_t)0xFFFFFFF0u) return PSIMP_ERR_TOO_LARGE;
    r = PSIMP__GROW(m->ctx, m->groups, m->cap_g, m->ng + 1);
    if (r) return r;
    if (2 * (m->ng + 1) > m->cap_gh) {
        size_t cap = m->cap_gh ? 2 * m->cap_gh : 64, k;
        psimp_index *t = PSIMP__CAST(psimp_index *, psimp__calloc_array(m->ctx, cap, sizeof(psimp_index)));
        if (!t) return PSIMP_ERR_OUT_OF_MEMORY;
        psimp__free(m->ctx, m->ghash, m->cap_gh * sizeof(psimp_index));
        m->ghash = t;
        m->cap_gh = cap;
        for (k = 0; k < m->ng; ++k)
            m->ghash[psimp__io_msh_slot(m, m->groups[k].name, strlen(m->groups[k].name))] = (psimp_index)(k + 1);
    }
    g = &m->groups[m->ng];
    memset(g, 0, sizeof(*g));
    memcpy(g->name, name, n);
    g->name[n] = '\0';
    g->kind = PSIMP_SURFACE_NONE;
    g->building = PSIMP_NONE;
    m->ghash[psimp__io_msh_slot(m, g->name, strlen(g->name))] = (psimp_index)(m->ng + 1);
    m->cur_group = (psimp_index)m->ng;
    m->ng++;
    return PSIMP_OK;
}

/* Makes the group called name[0..n) current (OBJ `g`), adding it when new. Faces read before the
 * first group go to a group "default". Names are cut to 63 bytes. */
PSIMP__MAYBE_UNUSED static psimp_result psimp__io_msh_group(psimp__io_msh *m, const char *name, size_t n)
{
    psimp_result r;
    size_t k, slot;
    if (n > sizeof(m->groups[0].name) - 1) n = sizeof(m->groups[0].name) - 1;
    if (m->ng == 0 && m->nf > 0) {
        r = PSIMP__GROW(m->ctx, m->fgroup, m->cap_fg, m->nf);
        if (r) return r;
        for (k = 0; k < m->nf; ++k) m->fgroup[k] = 0;
        r = psimp__io_msh_add_group(m, "default", 7);
        if (r) return r;
    }
    if (m->ng) {
        slot = psimp__io_msh_slot(m, name, n);
        if (m->ghash[slot]) { m->cur_group = m->ghash[slot] - 1; return PSIMP_OK; }
    }
    return psimp__io_msh_add_group(m, name, n);
}

/* ---- PLY ---- */
enum { PSIMP__IO_I8, PSIMP__IO_U8, PSIMP__IO_I16, PSIMP__IO_U16, PSIMP__IO_I32, PSIMP__IO_U32,
       PSIMP__IO_F32, PSIMP__IO_F64 };
static const unsigned char psimp__io_type_size[8] = {1, 1, 2, 2, 4, 4, 4, 8};
static const char *const psimp__io_type_names[16] = {
    "char", "int8", "uchar", "uint8", "short", "int16", "ushort", "uint16",
    "int", "int32", "uint", "uint32", "float", "float32", "double", "float64"};
enum { PSIMP__IO_ASCII = 0, PSIMP__IO_LE = 1, PSIMP__IO_BE = 2 };

typedef struct psimp__io_ply_prop {
    char name[64];   /* truncated names (>= 64 chars) never match: name_ok = 0 */
    int name_ok, type, is_list, count_type;
} psimp__io_ply_prop;
typedef struct psimp__io_ply_elem {
    char name[64];
    size_t count, first, nprops;
} psimp__io_ply_elem;
typedef struct psimp__io_ply {
    int format, swap;
    psimp__io_ply_elem *elems;
    psimp__io_ply_prop *props;
    size_t nelem, nprop, cap_elem, cap_prop;
    double *list;    /* scratch for one list property */
    size_t cap_list, nlist;
} psimp__io_ply;

PSIMP__MAYBE_UNUSED static int psimp__io_host_le(void)
{
    const uint16_t one = 1;
    unsigned char b;
    memcpy(&b, &one, 1);
    return b == 1;
}

static int psimp__io_ply_type(const char *t, size_t n)
{
    int i;
    for (i = 0; i < 16; ++i)
        if (strlen(psimp__io_type_names[i]) == n && memcmp(psimp__io_type_names[i], t, n) == 0) return i / 2;
    return -1;
}

static void psimp__io_copy_name(char *dst, int *ok, const char *src, size_t n)
{
    if (n > 63) { n = 63; if (ok) *ok = 0; } else if (ok) *ok = 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

static int psimp__io_tok_is(const char *t, size_t n, const char *w)
{
    return strlen(w) == n && memcmp(t, w, n) == 0;
}

/* One header line (after "ply"): format / comment / obj_info / element / property / end_header.
 * Sets *end at end_header. */
static psimp_result psimp__io_ply_header_line(psimp__io_ply *h, void *ctx, const char *line, size_t n,
                                              size_t lineno, int *at_end, psimp_diag *diag)
{
    const char *p = line, *end = line + n, *t[6];
    size_t tn[6], k = 0;
    while (k < 6 && psimp__io_line_token(&p, end, 0, &t[k], &tn[k])) ++k;
    if (k == 0) return PSIMP_OK;
    if (psimp__io_tok_is(t[0], tn[0], "comment") || psimp__io_tok_is(t[0], tn[0], "obj_info")) return PSIMP_OK;
    if (psimp__io_tok_is(t[0], tn[0], "end_header")) { *at_end = 1; return PSIMP_OK; }
    if (psimp__io_tok_is(t[0], tn[0], "format")) {
        if (k < 2) return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: format without a value", lineno);
        if (psimp__io_tok_is(t[1], tn[1], "ascii")) h->format = PSIMP__IO_ASCII;
        else if (psimp__io_tok_is(t[1], tn[1], "binary_little_endian")) h->format = PSIMP__IO_LE;
        else if (psimp__io_tok_is(t[1], tn[1], "binary_big_endian")) h->format = PSIMP__IO_BE;
        else return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, lineno, 0, "PLY line %z: unknown format %t", lineno, t[1], tn[1]);
        return PSIMP_OK;
    }
    if (psimp__io_tok_is(t[0], tn[0], "element")) {
        long long c = -1;
        psimp_result r;
        if (k != 3 || !psimp__io_parse_ll(t[2], tn[2], &c) || c < 0)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: expected 'element NAME COUNT'", lineno);
        if ((unsigned long long)c > (unsigned long long)SIZE_MAX)
            return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, lineno, 0, "PLY line %z: element count too large", lineno);
        r = PSIMP__GROW(ctx, h->elems, h->cap_elem, h->nelem + 1);
        if (r) return r;
        psimp__io_copy_name(h->elems[h->nelem].name, NULL, t[1], tn[1]);
        h->elems[h->nelem].count = (size_t)c;
        h->elems[h->nelem].first = h->nprop;
        h->elems[h->nelem].nprops = 0;
        h->nelem++;
        return PSIMP_OK;
    }
    if (psimp__io_tok_is(t[0], tn[0], "property")) {
        psimp__io_ply_prop *pr;
        int list = k >= 2 && psimp__io_tok_is(t[1], tn[1], "list");
        size_t ti = list ? 3 : 1, ni = list ? 4 : 2;
        psimp_result r;
        if (h->nelem == 0)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: property before any element", lineno);
        if (k != ni + 1)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0,
                                       list ? "PLY line %z: expected 'property list COUNT_TYPE ITEM_TYPE NAME'"
                                            : "PLY line %z: expected 'property TYPE NAME'", lineno);
        r = PSIMP__GROW(ctx, h->props, h->cap_prop, h->nprop + 1);
        if (r) return r;
        pr = &h->props[h->nprop];
        pr->is_list = list;
        pr->type = psimp__io_ply_type(t[ti], tn[ti]);
        pr->count_type = list ? psimp__io_ply_type(t[2], tn[2]) : 0;
        psimp__io_copy_name(pr->name, &pr->name_ok, t[ni], tn[ni]);
        if (pr->type < 0)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: property %t has unknown type %t",
                                       lineno, t[ni], tn[ni], t[ti], tn[ti]);
        if (list && (pr->count_type < 0 || pr->count_type >= PSIMP__IO_F32))
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: list %t has bad count type %t",
                                       lineno, t[ni], tn[ni], t[2], tn[2]);
        h->nprop++;
        h->elems[h->nelem - 1].nprops++;
        return PSIMP_OK;
    }
    return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY line %z: unknown header keyword %t", lineno, t[0], tn[0]);
}

static psimp_result psimp__io_ply_header(psimp__io_src *s, psimp__io_ply *h, psimp_diag *diag)
{
    const char *line, *p;
    size_t n, tn, lineno = 1;
    const char *t;
    int got_format = 0, end = 0;
    psimp_result r;
    if (!psimp__io_next_line(s, &line, &n))
        return s->err ? s->err : psimp__io_fail(diag, PSIMP_ERR_PARSE, 1, 0, "PLY: empty file");
    p = line;
    if (!psimp__io_line_token(&p, line + n, 0, &t, &tn) || !psimp__io_tok_is(t, tn, "ply") ||
        psimp__io_line_token(&p, line + n, 0, &t, &tn))
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 1, 0, "PLY line 1: not a PLY file (no 'ply' magic)");
    for (;;) {
        if (!psimp__io_next_line(s, &line, &n)) {
            if (s->err) return psimp__io_fail(diag, s->err, lineno, 0, "PLY: reading the header failed");
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, psimp__io_offset(s), "PLY line %z: file ends before end_header", lineno);
        }
        ++lineno;
        p = line;
        if (psimp__io_line_token(&p, line + n, 0, &t, &tn) && psimp__io_tok_is(t, tn, "format")) got_format = 1;
        r = psimp__io_ply_header_line(h, s->ctx, line, n, lineno, &end, diag);
        if (r != PSIMP_OK) {
            if (r == PSIMP_ERR_OUT_OF_MEMORY)
                psimp__io_fail(diag, r, lineno, 0, "PLY line %z: out of memory", lineno);
            return r;
        }
        if (end) break;
    }
    if (!got_format) return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, 0, "PLY: no format line in the header");
    h->swap = h->format != PSIMP__IO_ASCII && ((h->format == PSIMP__IO_LE) != psimp__io_host_le());
    s->line = lineno + 1;
    return PSIMP_OK;
}

/* Loads a binary scalar of `type` at p (swapping bytes when asked) as a double. */
static double psimp__io_bin_value(const unsigned char *p, int type, int swap)
{
    unsigned char b[8];
    size_t n = psimp__io_type_size[type], i;
    if (swap) for (i = 0; i < n; ++i) b[i] = p[n - 1 - i];
    else memcpy(b, p, n);
    switch (type) {
    case PSIMP__IO_I8: { int8_t v; memcpy(&v, b, 1); return (double)v; }
    case PSIMP__IO_U8: return (double)b[0];
    case PSIMP__IO_I16: { int16_t v; memcpy(&v, b, 2); return (double)v; }
    case PSIMP__IO_U16: { uint16_t v; memcpy(&v, b, 2); return (double)v; }
    case PSIMP__IO_I32: { int32_t v; memcpy(&v, b, 4); return (double)v; }
    case PSIMP__IO_U32: { uint32_t v; memcpy(&v, b, 4); return (double)v; }
    case PSIMP__IO_F32: { float v; memcpy(&v, b, 4); return (double)v; }
    default: { double v; memcpy(&v, b, 8); return v; }
    }
}

/* Next whitespace-separated token of an ASCII body (may cross lines; s->line counts them). */
static int psimp__io_token(psimp__io_src *s, const char **tok, size_t *n)
{
    size_t k;
    for (;;) {
        while (s->pos < s->len) {
            unsigned char c = s->p[s->pos];
            if (c == '\n') s->line++;
            else if (!psimp__io_is_space(c)) goto found;
            s->pos++;
        }
        if (!psimp__io_fill(s, 1)) return 0;
    }
found:
    k = 0;
    for (;;) {
        while (s->pos + k < s->len && s->p[s->pos + k] != '\n' && !psimp__io_is_space(s->p[s->pos + k])) ++k;
        if (s->pos + k < s->len) break;
        if (!psimp__io_fill(s, k + 1)) break;
    }
    if (s->err) return 0;
    *tok = PSIMP__CAST(const char *, (const void *)(s->p + s->pos));
    *n = k;
    s->pos += k;
    return 1;
}

/* Reads one value of `type` (ASCII token or binary). Non-finite values come back as NaN. */
static psimp_result psimp__io_ply_value(psimp__io_src *s, const psimp__io_ply *h, int type,
                                        double *v, psimp_diag *diag)
{
    if (h->format == PSIMP__IO_ASCII) {
        const char *t;
        size_t n;
        int ok;
        if (!psimp__io_token(s, &t, &n)) {
            if (s->err) return psimp__io_fail(diag, s->err, s->line, psimp__io_offset(s), "PLY: read failed");
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, s->line, psimp__io_offset(s), "PLY line %z: file ends inside the data", s->line);
        }
        ok = psimp__io_parse_double(t, n, v);
        if (ok == 0) return psimp__io_fail(diag, PSIMP_ERR_PARSE, s->line, psimp__io_offset(s), "PLY line %z: %t is not a number", s->line, t, n);
        if (ok < 0) *v = (double)NAN;
        return PSIMP_OK;
    }
    if (!psimp__io_fill(s, psimp__io_type_size[type])) {
        if (s->err) return psimp__io_fail(diag, s->err, 0, psimp__io_offset(s), "PLY: read failed");
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, psimp__io_offset(s), "PLY byte %z: file ends inside the data (truncated)", psimp__io_offset(s));
    }
    *v = psimp__io_bin_value(s->p + s->pos, type, h->swap);
    s->pos += psimp__io_type_size[type];
    if (!psimp__isfinite(*v)) *v = (double)NAN;
    return PSIMP_OK;
}

/* Reads one row of element e: scalar property j goes to vals[slot[j]] when slot[j] >= 0; the
 * items of list property `keep_list` go to h->list (h->nlist); other lists are skipped. */
static psimp_result psimp__io_ply_row(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e,
                                      const int *slot, size_t keep_list, double *vals, psimp_diag *diag)
{
    size_t j, i;
    psimp_result r;
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        double v, lim;
        size_t cnt, isz;
        r = psimp__io_ply_value(s, h, pr->is_list ? pr->count_type : pr->type, &v, diag);
        if (r) return r;
        if (!pr->is_list) {
            if (slot && slot[j] >= 0) vals[slot[j]] = v;
            continue;
        }
        isz = h->format == PSIMP__IO_ASCII ? 1 : psimp__io_type_size[pr->type];
        lim = (double)(psimp__io_remaining(s) / isz);
        if (!(v >= 0.0 && v <= lim) || v != (double)(size_t)v)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, h->format == PSIMP__IO_ASCII ? s->line : 0, psimp__io_offset(s),
                                  "PLY line %z / byte %z: bad list count (negative, fractional or more than the file holds)",
                                  s->line, psimp__io_offset(s));
        cnt = (size_t)v;
        if (j == keep_list) { /* grown as items arrive: a lying count cannot reserve memory */
            h->nlist = 0;
        }
        if (h->format != PSIMP__IO_ASCII && j != keep_list) { /* skip the items in one go */
            size_t bytes = cnt * isz;
            while (bytes) {
                size_t a;
                if (!psimp__io_fill(s, 1))
                    return psimp__io_fail(diag, s->err ? s->err : PSIMP_ERR_PARSE, 0, psimp__io_offset(s),
                                          "PLY byte %z: file ends inside a list (truncated)", psimp__io_offset(s));
                a = s->len - s->pos;
                if (a > bytes) a = bytes;
                s->pos += a;
                bytes -= a;
            }
            continue;
        }
        for (i = 0; i < cnt; ++i) {
            r = psimp__io_ply_value(s, h, pr->type, &v, diag);
            if (r) return r;
            if (j == keep_list) {
                r = PSIMP__GROW(s->ctx, h->list, h->cap_list, i + 1);
                if (r) return r;
                h->list[i] = v;
                h->nlist = i + 1;
            }
        }
    }
    return PSIMP_OK;
}

static size_t psimp__io_ply_minrow(const psimp__io_ply *h, const psimp__io_ply_elem *e, int *fixed)
{
    size_t j, n = 0;
    *fixed = h->format != PSIMP__IO_ASCII;
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        if (h->format == PSIMP__IO_ASCII) n += 2;
        else if (pr->is_list) { n += psimp__io_type_size[pr->count_type]; *fixed = 0; }
        else n += psimp__io_type_size[pr->type];
    }
    return n;
}

static psimp_result psimp__io_ply_truncated(psimp__io_src *s, const psimp__io_ply *h,
                                            const psimp__io_ply_elem *e, size_t row, psimp_diag *diag)
{
    if (s->err) return psimp__io_fail(diag, s->err, 0, psimp__io_offset(s), "PLY: read failed");
    return psimp__io_fail(diag, PSIMP_ERR_PARSE, h->format == PSIMP__IO_ASCII ? s->line : 0, psimp__io_offset(s),
                          "PLY byte %z: file ends in element '%s' at row %z of %z (truncated)",
                          psimp__io_offset(s), e->name, row, e->count);
}

/* Skips every row of an element we do not read. */
static psimp_result psimp__io_ply_skip(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e, psimp_diag *diag)
{
    int fixed;
    size_t row = psimp__io_ply_minrow(h, e, &fixed), i;
    psimp_result r;
    if (e->nprops == 0) return PSIMP_OK;
    if (fixed) {
        size_t bytes;
        if (!psimp__size_mul(e->count, row, &bytes)) /* only possible when the size is unknown */
            return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, 0, psimp__io_offset(s), "PLY: element '%s' is too large", e->name);
        while (bytes) {
            size_t a;
            if (!psimp__io_fill(s, 1)) return psimp__io_ply_truncated(s, h, e, e->count - bytes / row, diag);
            a = s->len - s->pos;
            if (a > bytes) a = bytes;
            s->pos += a;
            bytes -= a;
        }
        return PSIMP_OK;
    }
    for (i = 0; i < e->count; ++i) {
        r = psimp__io_ply_row(s, h, e, NULL, (size_t)-1, NULL, diag);
        if (r) return r;
    }
    return PSIMP_OK;
}

/* Slots of the vertex values we read: x y z nx ny nz label. */
enum { PSIMP__IO_SX, PSIMP__IO_SY, PSIMP__IO_SZ, PSIMP__IO_SNX, PSIMP__IO_SNY, PSIMP__IO_SNZ,
       PSIMP__IO_SLAB, PSIMP__IO_NSLOT };

/* Adds one point (skips it when a coordinate is not finite). v: the 7 slots. */
static psimp_result psimp__io_pts_push(psimp__io_pts *b, const double *v, size_t row, psimp_diag *diag)
{
    double *q;
    if (!psimp__isfinite(v[0]) || !psimp__isfinite(v[1]) || !psimp__isfinite(v[2])) { b->skipped++; return PSIMP_OK; }
    if (b->count >= b->cap_xyz / 3) {
        psimp_result r = psimp__io_pts_room(b, b->count + 1, 0);
        if (r) return r;
    }
    q = b->xyz + 3 * b->count;
    q[0] = v[0]; q[1] = v[1]; q[2] = v[2];
    if (b->want_normals) { q = b->nrm + 3 * b->count; q[0] = v[3]; q[1] = v[4]; q[2] = v[5]; }
    if (b->want_labels) {
        if (!(v[PSIMP__IO_SLAB] >= -2147483648.0 && v[PSIMP__IO_SLAB] <= 2147483647.0))
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, row, "PLY: label of vertex %z does not fit a 32-bit int", row);
        b->lab[b->count] = (int32_t)v[PSIMP__IO_SLAB];
    }
    b->count++;
    return PSIMP_OK;
}

/* Unsigned loads in host order or byte-swapped (the shifts compile to bswap). */
static uint16_t psimp__io_ld16(const unsigned char *p, int swap)
{
    uint16_t u;
    memcpy(&u, p, 2);
    return swap ? (uint16_t)((u >> 8) | (u << 8)) : u;
}
static uint32_t psimp__io_ld32(const unsigned char *p, int swap)
{
    uint32_t u;
    memcpy(&u, p, 4);
    if (swap) u = (u >> 24) | ((u >> 8) & 0xFF00u) | ((u << 8) & 0xFF0000u) | (u << 24);
    return u;
}
static uint64_t psimp__io_ld64(const unsigned char *p, int swap)
{
    uint64_t u;
    memcpy(&u, p, 8);
    if (swap) {
        u = (u >> 32) | (u << 32);
        u = ((u >> 16) & 0x0000FFFF0000FFFFull) | ((u & 0x0000FFFF0000FFFFull) << 16);
        u = ((u >> 8) & 0x00FF00FF00FF00FFull) | ((u & 0x00FF00FF00FF00FFull) << 8);
    }
    return u;
}

/* One property of `rows` fixed-size records (`stride` bytes apart) as doubles, to out[0],
 * out[ostride], ...: the values of psimp__io_bin_value, with one type switch per column instead
 * of one per value. */
static void psimp__io_col(const unsigned char *p, size_t rows, size_t stride, int type, int swap,
                          double *out, size_t ostride)
{
    size_t i;
    switch (type) {
    case PSIMP__IO_I8:
        for (i = 0; i < rows; ++i, p += stride, out += ostride) { int8_t v; memcpy(&v, p, 1); *out = (double)v; }
        break;
    case PSIMP__IO_U8:
        for (i = 0; i < rows; ++i, p += stride, out += ostride) *out = (double)p[0];
        break;
    case PSIMP__IO_I16:
        for (i = 0; i < rows; ++i, p += stride, out += ostride) {
            uint16_t u = psimp__io_ld16(p, swap);
            int16_t v;
            memcpy(&v, &u, 2);
            *out = (double)v;
        }
        break;
    case PSIMP__IO_U16:
        for (i = 0; i < rows; ++i, p += stride, out += ostride) *out = (double)psimp__io_ld16(p, swap);
        break;
    case PSIMP__IO_I32:
        for (i = 0; i < rows; ++i, p += stride, out += ostride) {
            uint32_t u = psimp__io_ld32(p, swap);
            int32_t v;
            memcpy(&v, &u, 4);
            *out = (double)v;
        }
        break;
    case PSIMP__IO_U32:
        for (i = 0; i < rows; ++i, p += stride, out += ostride) *out = (double)psimp__io_ld32(p, swap);
        break;
    case PSIMP__IO_F32:
        for (i = 0; i < rows; ++i, p += stride, out += ostride) {
            uint32_t u = psimp__io_ld32(p, swap);
            float v;
            memcpy(&v, &u, 4);
            *out = (double)v;
        }
        break;
    default:
        for (i = 0; i < rows; ++i, p += stride, out += ostride) {
            uint64_t u = psimp__io_ld64(p, swap);
            memcpy(out, &u, 8);
        }
        break;
    }
}

static double psimp__io_f32(const unsigned char *p, int swap)
{
    uint32_t u = psimp__io_ld32(p, swap);
    float f;
    memcpy(&f, &u, 4);
    return (double)f;
}
static double psimp__io_f64(const unsigned char *p, int swap)
{
    uint64_t u = psimp__io_ld64(p, swap);
    double d;
    memcpy(&d, &u, 8);
    return d;
}

/* Three float or double properties of one type (x y z) in one pass, to out[3 i + k], and when
 * nout is given the next three (off[3..5], nx ny nz) to nout: the layouts of nearly every binary
 * cloud. Returns the rows whose first three values are finite. */
static size_t psimp__io_col3(const unsigned char *p, size_t rows, size_t stride, const size_t *off, int type,
                             int swap, double *out, double *nout)
{
    size_t i, n = 0, o0 = off[0], o1 = off[1], o2 = off[2], o3 = nout ? off[3] : 0, o4 = nout ? off[4] : 0,
           o5 = nout ? off[5] : 0;
    int f32 = type == PSIMP__IO_F32;
    for (i = 0; i < rows; ++i, p += stride, out += 3) {
        double x, y, z;
        if (f32) { x = psimp__io_f32(p + o0, swap); y = psimp__io_f32(p + o1, swap); z = psimp__io_f32(p + o2, swap); }
        else { x = psimp__io_f64(p + o0, swap); y = psimp__io_f64(p + o1, swap); z = psimp__io_f64(p + o2, swap); }
        out[0] = x; out[1] = y; out[2] = z;
        if (nout) {
            if (f32) {
                nout[0] = psimp__io_f32(p + o3, swap); nout[1] = psimp__io_f32(p + o4, swap);
                nout[2] = psimp__io_f32(p + o5, swap);
            } else {
                nout[0] = psimp__io_f64(p + o3, swap); nout[1] = psimp__io_f64(p + o4, swap);
                nout[2] = psimp__io_f64(p + o5, swap);
            }
            nout += 3;
        }
        n += (size_t)((x - x == 0.0) & (y - y == 0.0) & (z - z == 0.0));
    }
    return n;
}

/* Three properties (x y z, or nx ny nz) of any types to out[3 i + k]; returns the rows whose
 * three values are finite. */
static size_t psimp__io_xyz_cols(const unsigned char *p, size_t rows, size_t stride, const size_t *off,
                                 const size_t *typ, int swap, double *out)
{
    size_t i, j, n = 0;
    if (typ[0] >= PSIMP__IO_F32 && typ[1] == typ[0] && typ[2] == typ[0])
        return psimp__io_col3(p, rows, stride, off, (int)typ[0], swap, out, NULL);
    for (j = 0; j < 3; ++j) psimp__io_col(p + off[j], rows, stride, (int)typ[j], swap, out + j, 3);
    for (i = 0; i < rows; ++i, out += 3)
        n += (size_t)((out[0] - out[0] == 0.0) & (out[1] - out[1] == 0.0) & (out[2] - out[2] == 0.0));
    return n;
}

/* A label column of an integer type (int8 .. uint32) as int32. Returns 0 when a uint32 value
 * does not fit (the caller then checks the rows it keeps). */
static int psimp__io_col_i32(const unsigned char *p, size_t rows, size_t stride, int type, int swap, int32_t *out)
{
    size_t i;
    uint32_t big = 0;
    switch (type) {
    case PSIMP__IO_I8:
        for (i = 0; i < rows; ++i, p += stride) { int8_t v; memcpy(&v, p, 1); out[i] = v; }
        break;
    case PSIMP__IO_U8:
        for (i = 0; i < rows; ++i, p += stride) out[i] = p[0];
        break;
    case PSIMP__IO_I16:
        for (i = 0; i < rows; ++i, p += stride) {
            uint16_t u = psimp__io_ld16(p, swap);
            int16_t v;
            memcpy(&v, &u, 2);
            out[i] = v;
        }
        break;
    case PSIMP__IO_U16:
        for (i = 0; i < rows; ++i, p += stride) out[i] = psimp__io_ld16(p, swap);
        break;
    default:
        for (i = 0; i < rows; ++i, p += stride) {
            uint32_t u = psimp__io_ld32(p, swap);
            big |= u;
            memcpy(&out[i], &u, 4);
        }
        break;
    }
    return type != PSIMP__IO_U32 || big <= 0x7FFFFFFFu;
}

/* Converts `rows` records at p, column by column, into the builder from b->count on, then drops
 * the rows with a non-finite coordinate (counted in b->skipped). A label that may not fit int32
 * (float, double, or a uint32 above INT32_MAX in this chunk) is checked on the rows kept only.
 * row0: vertex index of the first record. Room for b->count + rows points must exist. */
static psimp_result psimp__io_ply_cols(const unsigned char *p, size_t rows, size_t stride, const size_t *off,
                                       const size_t *typ, int swap, size_t row0, psimp__io_pts *b, psimp_diag *diag)
{
    size_t c = b->count, n = c, i;
    int lab_chk = b->want_labels && typ[PSIMP__IO_SLAB] >= PSIMP__IO_F32;
    double *q = b->xyz + 3 * c, *nq = b->want_normals ? b->nrm + 3 * c : NULL;
    if (nq && typ[0] >= PSIMP__IO_F32 && typ[1] == typ[0] && typ[2] == typ[0] && typ[3] == typ[0] &&
        typ[4] == typ[0] && typ[5] == typ[0]) {
        n += psimp__io_col3(p, rows, stride, off, (int)typ[0], swap, q, nq);
    } else {
        n += psimp__io_xyz_cols(p, rows, stride, off, typ, swap, q);
        if (nq) psimp__io_xyz_cols(p, rows, stride, off + 3, typ + 3, swap, nq);
    }
    if (b->want_labels && !lab_chk)
        lab_chk = !psimp__io_col_i32(p + off[PSIMP__IO_SLAB], rows, stride, (int)typ[PSIMP__IO_SLAB], swap, b->lab + c);
    if (n != c + rows || lab_chk) {
        for (i = 0, n = c; i < rows; ++i) {
            const double *x = q + 3 * i;
            if (!psimp__isfinite(x[0]) || !psimp__isfinite(x[1]) || !psimp__isfinite(x[2])) continue;
            if (lab_chk) {
                double v = psimp__io_bin_value(p + i * stride + off[PSIMP__IO_SLAB], (int)typ[PSIMP__IO_SLAB], swap);
                if (!(v >= -2147483648.0 && v <= 2147483647.0))
                    return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, row0 + i,
                                          "PLY: label of vertex %z does not fit a 32-bit int", row0 + i);
                b->lab[n] = (int32_t)v;
            } else if (b->want_labels) b->lab[n] = b->lab[c + i];
            if (n != c + i) {
                memmove(b->xyz + 3 * n, x, 3 * sizeof(double));
                if (nq) memmove(b->nrm + 3 * n, nq + 3 * i, 3 * sizeof(double));
            }
            ++n;
        }
    }
    b->skipped += rows - (n - c);
    b->count = n;
    return PSIMP_OK;
}

/* Binary vertices with fixed-size rows, in window-sized batches. */
static psimp_result psimp__io_ply_vert_fixed(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e,
                                             const int *slot, psimp__io_pts *b, psimp__io_msh *m, psimp_diag *diag)
{
    size_t off[PSIMP__IO_NSLOT], typ[PSIMP__IO_NSLOT], row = 0, j, done = 0;
    psimp_result r;
    for (j = 0; j < PSIMP__IO_NSLOT; ++j) { off[j] = 0; typ[j] = PSIMP__IO_U8; } /* unused slots: 1 byte, in the row */
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        if (slot[j] >= 0) { off[slot[j]] = row; typ[slot[j]] = (size_t)pr->type; }
        row += psimp__io_type_size[pr->type];
    }
    while (done < e->count) {
        size_t rows, i;
        const unsigned char *p;
        if (!psimp__io_fill(s, row)) return psimp__io_ply_truncated(s, h, e, done, diag);
        rows = (s->len - s->pos) / row;
        if (rows > e->count - done) rows = e->count - done;
        p = s->p + s->pos;
        if (b) {
            r = psimp__io_pts_room(b, b->count + rows, 0);
            if (r) return r;
            r = psimp__io_ply_cols(p, rows, row, off, typ, h->swap, done, b, diag);
            if (r) return r;
        } else {
            double *q;
            r = PSIMP__GROW(m->ctx, m->pos, m->cap_pos, 3 * (m->nv + rows));
            if (r) return r;
            q = m->pos + 3 * m->nv;
            if (psimp__io_xyz_cols(p, rows, row, off, typ, h->swap, q) != rows)
                for (i = 0; i < rows; ++i)
                    if (!psimp__isfinite(q[3 * i]) || !psimp__isfinite(q[3 * i + 1]) || !psimp__isfinite(q[3 * i + 2]))
                        return psimp__io_fail(diag, PSIMP_ERR_NONFINITE, 0, psimp__io_offset(s) + i * row,
                                              "PLY byte %z: vertex %z has a NaN or infinite coordinate",
                                              psimp__io_offset(s) + i * row, done + i);
            m->nv += rows;
        }
        s->pos += rows * row;
        done += rows;
    }
    return PSIMP_OK;
}

static psimp_result psimp__io_ply_vertices(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e,
                                           const char *label, psimp__io_pts *b, psimp__io_msh *m, psimp_diag *diag)
{
    static const char *const names[6] = {"x", "y", "z", "nx", "ny", "nz"};
    int slot[64], *sl = slot, found[PSIMP__IO_NSLOT], fixed;
    size_t j, k, i, reserve;
    psimp_result r = PSIMP_OK;
    double v[PSIMP__IO_NSLOT];
    if (e->nprops > 64) {
        sl = PSIMP__CAST(int *, psimp__alloc_array(s->ctx, e->nprops, sizeof(int)));
        if (!sl) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (k = 0; k < PSIMP__IO_NSLOT; ++k) found[k] = 0;
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        sl[j] = -1;
        if (!pr->name_ok) continue;
        for (k = 0; k < 6; ++k) if (!strcmp(pr->name, names[k]) && !found[k]) break;
        if (k == 6 && !(label && b && !strcmp(pr->name, label) && !found[PSIMP__IO_SLAB])) continue;
        if (pr->is_list) {
            r = psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 0, "PLY: vertex property '%s' is a list", pr->name);
            goto done;
        }
        sl[j] = (int)k;
        found[k] = 1;
    }
    if (!found[0] || !found[1] || !found[2]) {
        r = psimp__io_fail(diag, PSIMP_ERR_NOT_FOUND, 0, 0, "PLY: element vertex lacks x, y or z");
        goto done;
    }
    if (label && b && !found[PSIMP__IO_SLAB]) {
        r = psimp__io_fail(diag, PSIMP_ERR_NOT_FOUND, 0, 0, "PLY: no vertex property '%s' (asked as label)", label);
        goto done;
    }
    if (!(found[3] && found[4] && found[5]))
        for (j = 0; j < e->nprops; ++j) if (sl[j] >= 3 && sl[j] <= 5) sl[j] = -1;
    reserve = psimp__io_remaining(s) == SIZE_MAX && e->count > 65536 ? 65536 : e->count;
    if (b) {
        b->want_normals = found[3] && found[4] && found[5];
        b->want_labels = label != NULL;
        r = psimp__io_pts_room(b, reserve, 1);
    } else {
        if (e->count > (size_t)0xFFFFFFFEu) { r = psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, 0, 0, "PLY: too many vertices for 32-bit indices"); goto done; }
        r = PSIMP__IO_RESERVE(m->ctx, m->pos, m->cap_pos, 3 * reserve);
    }
    if (r) goto done;
    psimp__io_ply_minrow(h, e, &fixed);
    if (fixed) { r = psimp__io_ply_vert_fixed(s, h, e, sl, b, m, diag); goto done; }
    for (k = 0; k < PSIMP__IO_NSLOT; ++k) v[k] = 0.0;
    for (i = 0; i < e->count && r == PSIMP_OK; ++i) {
        r = psimp__io_ply_row(s, h, e, sl, (size_t)-1, v, diag);
        if (r) break;
        if (b) { r = psimp__io_pts_push(b, v, i, diag); continue; }
        if (!psimp__isfinite(v[0]) || !psimp__isfinite(v[1]) || !psimp__isfinite(v[2])) {
            r = psimp__io_fail(diag, PSIMP_ERR_NONFINITE, s->line, psimp__io_offset(s),
                               "PLY line %z: vertex %z has a NaN or infinite coordinate", s->line, i);
            break;
        }
        r = PSIMP__GROW(m->ctx, m->pos, m->cap_pos, 3 * (m->nv + 1));
        if (r) break;
        memcpy(m->pos + 3 * m->nv, v, 3 * sizeof(double));
        m->nv++;
    }
done:
    if (sl != slot) psimp__free(s->ctx, sl, e->nprops * sizeof(int));
    return r;
}

static psimp_result psimp__io_ply_faces(psimp__io_src *s, psimp__io_ply *h, const psimp__io_ply_elem *e,
                                        size_t nverts, psimp__io_msh *m, psimp_diag *diag)
{
    size_t j, keep = (size_t)-1, i, k;
    psimp_result r;
    for (j = 0; j < e->nprops; ++j) {
        const psimp__io_ply_prop *pr = &h->props[e->first + j];
        if (pr->is_list && (!strcmp(pr->name, "vertex_indices") || !strcmp(pr->name, "vertex_index"))) { keep = j; break; }
    }
    if (keep == (size_t)-1)
        return psimp__io_fail(diag, PSIMP_ERR_NOT_FOUND, 0, 0, "PLY: element face has no list vertex_indices");
    for (i = 0; i < e->count; ++i) {
        h->nlist = 0;
        r = psimp__io_ply_row(s, h, e, NULL, keep, NULL, diag);
        if (r) return r;
        r = PSIMP__GROW(m->ctx, m->idx, m->cap_idx, m->ni + h->nlist);
        if (r) return r;
        for (k = 0; k < h->nlist; ++k) {
            double v = h->list[k];
            if (!(v >= 0.0 && v < (double)nverts) || v != (double)(size_t)v)
                return psimp__io_fail(diag, PSIMP_ERR_PARSE, h->format == PSIMP__IO_ASCII ? s->line : 0, psimp__io_offset(s),
                                      "PLY line %z / byte %z: face %z has a vertex index out of range (vertex count %z)",
                                      s->line, psimp__io_offset(s), i, nverts);
            m->idx[m->ni++] = (psimp_index)v;
        }
        r = psimp__io_msh_close_face(m, h->nlist);
        if (r) return r;
    }
    return PSIMP_OK;
}

/* Reads a PLY into a point builder (b) or a mesh builder (m). */
static psimp_result psimp__io_ply_read(psimp__io_src *s, const char *label, psimp__io_pts *b,
                                       psimp__io_msh *m, psimp_diag *diag)
{
    psimp__io_ply h;
    size_t vi = (size_t)-1, fi = (size_t)-1, i;
    int got_v = 0, got_f = 0;
    psimp_result r;
    memset(&h, 0, sizeof(h));
    r = psimp__io_ply_header(s, &h, diag);
    if (r) goto done;
    for (i = 0; i < h.nelem; ++i) {
        if (vi == (size_t)-1 && !strcmp(h.elems[i].name, "vertex")) vi = i;
        if (fi == (size_t)-1 && !strcmp(h.elems[i].name, "face")) fi = i;
    }
    if (vi == (size_t)-1) { r = psimp__io_fail(diag, PSIMP_ERR_NOT_FOUND, 0, 0, "PLY: no vertex element"); goto done; }
    if (!m || fi == (size_t)-1) got_f = 1;
    for (i = 0; i < h.nelem && !(got_v && got_f); ++i) {
        const psimp__io_ply_elem *e = &h.elems[i];
        int fixed;
        size_t minrow = psimp__io_ply_minrow(&h, e, &fixed), rem = psimp__io_remaining(s);
        if (minrow && rem != SIZE_MAX &&
            e->count > (h.format == PSIMP__IO_ASCII ? (rem / minrow) + 1 : rem / minrow)) {
            r = psimp__io_fail(diag, PSIMP_ERR_PARSE, h.format == PSIMP__IO_ASCII ? s->line : 0, psimp__io_offset(s),
                               "PLY: element '%s' claims %z rows but the %z bytes left hold at most %z (truncated or lying header)",
                               e->name, e->count, rem, rem / minrow + (h.format == PSIMP__IO_ASCII));
            goto done;
        }
        if (i == vi) { r = psimp__io_ply_vertices(s, &h, e, label, b, m, diag); got_v = 1; }
        else if (m && i == fi) { r = psimp__io_ply_faces(s, &h, e, h.elems[vi].count, m, diag); got_f = 1; }
        else r = psimp__io_ply_skip(s, &h, e, diag);
        if (r) goto done;
    }
done:
    if ((r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE) && diag && !diag->message[0])
        psimp__io_fail(diag, r, 0, psimp__io_offset(s), "PLY: out of memory at byte %z", psimp__io_offset(s));
    psimp__free(s->ctx, h.elems, h.cap_elem * sizeof(*h.elems));
    psimp__free(s->ctx, h.props, h.cap_prop * sizeof(*h.props));
    psimp__free(s->ctx, h.list, h.cap_list * sizeof(double));
    return r;
}

/* ---- OBJ ---- */
static psimp_result psimp__io_obj_vertex(psimp__io_pts *b, psimp__io_msh *m, const char *p, const char *end,
                                         size_t lineno, size_t off, psimp_diag *diag)
{
    double v[PSIMP__IO_NSLOT];
    const char *t;
    size_t tn, k;
    int nonfinite = 0;
    psimp_result r;
    for (k = 0; k < 3; ++k) {
        int ok;
        if (!psimp__io_line_token(&p, end, 1, &t, &tn))
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off, "OBJ line %z: 'v' needs 3 coordinates", lineno);
        ok = psimp__io_parse_double(t, tn, &v[k]);
        if (ok == 0) return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off, "OBJ line %z: %t is not a number", lineno, t, tn);
        if (ok < 0) { nonfinite = 1; v[k] = (double)NAN; }
    }
    if (b) { v[3] = v[4] = v[5] = v[6] = 0.0; return psimp__io_pts_push(b, v, lineno, diag); }
    if (nonfinite)
        return psimp__io_fail(diag, PSIMP_ERR_NONFINITE, lineno, off, "OBJ line %z: NaN or infinite vertex coordinate", lineno);
    if (m->nv >= (size_t)0xFFFFFFFEu) return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, lineno, off, "OBJ line %z: too many vertices", lineno);
    r = PSIMP__GROW(m->ctx, m->pos, m->cap_pos, 3 * (m->nv + 1));
    if (r) return r;
    memcpy(m->pos + 3 * m->nv, v, 3 * sizeof(double));
    m->nv++;
    return PSIMP_OK;
}

static psimp_result psimp__io_obj_face(psimp__io_msh *m, const char *p, const char *end, size_t lineno,
                                       size_t off, psimp_diag *diag)
{
    const char *t;
    size_t tn, k = 0, j;
    psimp_result r;
    while (psimp__io_line_token(&p, end, 1, &t, &tn)) {
        long long ix = 0;
        for (j = 0; j < tn && t[j] != '/'; ++j) {}
        if (!psimp__io_parse_ll(t, j, &ix) || ix == 0)
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off, "OBJ line %z: bad face index %t", lineno, t, tn);
        if (ix < 0) ix += (long long)m->nv;
        else ix -= 1;
        if (ix < 0 || ix >= (long long)m->nv) {
            m->ni -= k;
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off, "OBJ line %z: face index %t out of range (%z vertices so far)",
                                  lineno, t, tn, m->nv);
        }
        r = PSIMP__GROW(m->ctx, m->idx, m->cap_idx, m->ni + 1);
        if (r) return r;
        m->idx[m->ni++] = (psimp_index)ix;
        ++k;
    }
    return psimp__io_msh_close_face(m, k);
}

static psimp_result psimp__io_obj_read(psimp__io_src *s, psimp__io_pts *b, psimp__io_msh *m, psimp_diag *diag)
{
    const char *line, *p, *end, *t;
    size_t n, tn, lineno = 0;
    psimp_result r = PSIMP_OK;
    size_t off0;
    psimp__io_skip_bom(s);
    while (r == PSIMP_OK) {
        off0 = psimp__io_offset(s); /* diag->byte_offset: start of the line */
        if (!psimp__io_next_line(s, &line, &n)) break;
        ++lineno;
        p = line;
        end = line + n;
        if (!psimp__io_line_token(&p, end, 1, &t, &tn)) continue;
        if (tn == 1 && t[0] == 'v') r = psimp__io_obj_vertex(b, m, p, end, lineno, off0, diag);
        else if (m && tn == 1 && t[0] == 'f') r = psimp__io_obj_face(m, p, end, lineno, off0, diag);
        else if (m && tn == 1 && t[0] == 'g') {
            const char *q = p, *e2 = end;
            while (q < e2 && psimp__io_is_space((unsigned char)*q)) ++q;
            while (e2 > q && psimp__io_is_space((unsigned char)e2[-1])) --e2;
            r = q < e2 ? psimp__io_msh_group(m, q, (size_t)(e2 - q)) : psimp__io_msh_group(m, "default", 7);
        }
        if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE)
            psimp__io_fail(diag, r, lineno, psimp__io_offset(s), "OBJ line %z: out of memory", lineno);
    }
    if (r == PSIMP_OK && s->err)
        r = psimp__io_fail(diag, s->err, lineno, psimp__io_offset(s), s->err == PSIMP_ERR_IO ? "OBJ: read failed" : "OBJ: out of memory");
    return r;
}

/* ---- XYZ ---- */
static int psimp__io_xyz_sep(int c) { return psimp__io_is_space(c) || c == ',' || c == ';'; }

static psimp_result psimp__io_xyz_read(psimp__io_src *s, psimp__io_pts *b, psimp_diag *diag)
{
    const char *line, *p, *end;
    size_t n, lineno = 0, cols = 0;
    psimp_result r = PSIMP_OK;
    size_t off0;
    psimp__io_skip_bom(s);
    while (r == PSIMP_OK) {
        double v[PSIMP__IO_NSLOT];
        size_t k = 0;
        off0 = psimp__io_offset(s); /* diag->byte_offset: start of the line */
        if (!psimp__io_next_line(s, &line, &n)) break;
        ++lineno;
        p = line;
        end = line + n;
        for (;;) {
            const char *t;
            double d = 0.0;
            int ok;
            while (p < end && psimp__io_xyz_sep((unsigned char)*p)) ++p;
            if (p >= end || *p == '#') break;
            t = p;
            while (p < end && !psimp__io_xyz_sep((unsigned char)*p) && *p != '#') ++p;
            ok = psimp__io_parse_double(t, (size_t)(p - t), &d);
            if (ok == 0)
                return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0 + (size_t)(t - line), "XYZ line %z: %t is not a number",
                                      lineno, t, (size_t)(p - t));
            if (k < 6) v[k] = ok < 0 ? (double)NAN : d;
            ++k;
        }
        if (k == 0) continue;
        if (cols == 0) {
            if (k < 3) return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0, "XYZ line %z: fewer than 3 numbers", lineno);
            cols = k;
            b->want_normals = k == 6;
            r = psimp__io_pts_room(b, 1024, 0);
            if (r) break;
        } else if (k != cols) {
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, lineno, off0,
                                  "XYZ line %z: %z numbers where the first line had %z", lineno, k, cols);
        }
        r = psimp__io_pts_push(b, v, lineno, diag);
    }
    if (r == PSIMP_OK && s->err) r = s->err;
    if (r == PSIMP_ERR_IO) psimp__io_fail(diag, r, lineno, psimp__io_offset(s), "XYZ: read failed after line %z", lineno);
    if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE)
        psimp__io_fail(diag, r, lineno, psimp__io_offset(s), "XYZ line %z: out of memory", lineno);
    return r;
}

/* ---- LAS ---- */
static uint32_t psimp__io_le32(const unsigned char *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static uint64_t psimp__io_le64(const unsigned char *p)
{
    return (uint64_t)psimp__io_le32(p) | ((uint64_t)psimp__io_le32(p + 4) << 32);
}
/* A little-endian int32 as a double (two's complement without implementation-defined casts). */
static double psimp__io_le32s(const unsigned char *p)
{
    uint32_t u = psimp__io_le32(p);
    return u >= 0x80000000u ? (double)u - 4294967296.0 : (double)u;
}
static double psimp__io_ledouble(const unsigned char *p)
{
    uint64_t u = psimp__io_le64(p);
    double d;
    memcpy(&d, &u, 8);
    return d;
}

/* Skips `bytes` bytes; 0 when the input ends first. */
static int psimp__io_skip(psimp__io_src *s, size_t bytes)
{
    while (bytes) {
        size_t a;
        if (!psimp__io_fill(s, 1)) return 0;
        a = s->len - s->pos;
        if (a > bytes) a = bytes;
        s->pos += a;
        bytes -= a;
    }
    return 1;
}

/* Minimum record length of LAS point formats 0..10. */
static const unsigned char psimp__io_las_reclen[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};

typedef struct psimp__io_las_info {
    unsigned fmt, reclen;
    uint64_t count;
    size_t offset;
    double sc[3], of[3];
} psimp__io_las_info;

/* Reads and checks the public header block (LAS 1.0 to 1.4). */
static psimp_result psimp__io_las_header(psimp__io_src *s, psimp__io_las_info *li, psimp_diag *diag)
{
    const unsigned char *h;
    unsigned minor, hsize;
    int k;
    if (!psimp__io_fill(s, 227))
        return psimp__io_fail(diag, s->err ? s->err : PSIMP_ERR_PARSE, 0, s->len - s->pos, "LAS: file shorter than the 227-byte header");
    h = s->p + s->pos;
    if (memcmp(h, "LASF", 4) != 0) return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 0, "LAS byte 0: no LASF signature");
    minor = h[25];
    hsize = (unsigned)h[94] | ((unsigned)h[95] << 8);
    li->offset = (size_t)psimp__io_le32(h + 96);
    li->fmt = h[104];
    li->reclen = (unsigned)h[105] | ((unsigned)h[106] << 8);
    li->count = psimp__io_le32(h + 107);
    if (h[24] != 1 || minor > 4)
        return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 24, "LAS byte 24: version %d.%d is not 1.0 to 1.4", (int)h[24], (int)minor);
    if (li->fmt & 0xC0u) /* LASzip marks compressed point formats with bit 7 (bit 6 in old versions) */
        return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 104, "LAZ is compressed and not supported; decompress with laszip first");
    if (li->fmt > 10) return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 104, "LAS byte 104: unknown point format %d", (int)li->fmt);
    if (li->reclen < psimp__io_las_reclen[li->fmt])
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 105, "LAS byte 105: record length %d is too short for point format %d",
                              (int)li->reclen, (int)li->fmt);
    if (hsize < 227 || li->offset < hsize)
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 94, "LAS byte 94: bad header size or point data offset");
    for (k = 0; k < 3; ++k) {
        li->sc[k] = psimp__io_ledouble(h + 131 + 8 * k);
        li->of[k] = psimp__io_ledouble(h + 155 + 8 * k);
        if (!psimp__isfinite(li->sc[k]) || li->sc[k] == 0.0 || !psimp__isfinite(li->of[k]))
            return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 131, "LAS byte 131: scale factors must be finite and non-zero, offsets finite");
    }
    if (minor >= 4 && hsize >= 375) { /* 1.4: the 64-bit count wins when set (legacy may be 0) */
        uint64_t c64;
        if (!psimp__io_fill(s, 375)) return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, 247, "LAS: file shorter than the 1.4 header");
        c64 = psimp__io_le64(s->p + s->pos + 247);
        if (c64 != 0) li->count = c64;
    }
    return PSIMP_OK;
}

static psimp_result psimp__io_las_read(psimp__io_src *s, const psimp_read_options *opt, psimp__io_pts *b, psimp_diag *diag)
{
    psimp__io_las_info li;
    size_t done = 0, rem, count;
    psimp_result r;
    memset(&li, 0, sizeof(li));
    r = psimp__io_las_header(s, &li, diag);
    if (r || li.reclen == 0) return r ? r : PSIMP_ERR_INTERNAL;
    if (!psimp__io_skip(s, li.offset - psimp__io_offset(s)))
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, li.offset, "LAS byte 96: point data offset %z is past the end of the file", li.offset);
    rem = psimp__io_remaining(s);
    if (rem != SIZE_MAX && li.count > (uint64_t)(rem / li.reclen))
        return psimp__io_fail(diag, PSIMP_ERR_PARSE, 0, li.offset, "LAS: header says %z points but the %z bytes left hold at most %z",
                              (size_t)(li.count > (uint64_t)SIZE_MAX ? SIZE_MAX : li.count), rem, rem / li.reclen);
    if (li.count > (uint64_t)SIZE_MAX) return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, 0, 107, "LAS: point count too large");
    count = (size_t)li.count;
    b->want_class = 1;
    r = psimp__io_pts_room(b, rem == SIZE_MAX && count > 65536 ? 65536 : count, 1);
    if (r) return r;
    while (done < count) {
        size_t rows, i;
        const unsigned char *p;
        if (!psimp__io_fill(s, li.reclen))
            return psimp__io_fail(diag, s->err ? s->err : PSIMP_ERR_PARSE, 0, psimp__io_offset(s),
                                  "LAS byte %z: file ends at point %z of %z (truncated)", psimp__io_offset(s), done, count);
        rows = (s->len - s->pos) / li.reclen;
        if (rows > count - done) rows = count - done;
        r = psimp__io_pts_room(b, b->count + rows, 0);
        if (r) return r;
        p = s->p + s->pos;
        for (i = 0; i < rows; ++i, p += li.reclen) {
            unsigned cls = li.fmt >= 6 ? p[16] : (p[15] & 0x1Fu);
            double x, y, z, *q;
            if ((opt->las_drop_classes[cls >> 5] >> (cls & 31u)) & 1u) continue;
            x = psimp__io_le32s(p) * li.sc[0] + li.of[0];
            y = psimp__io_le32s(p + 4) * li.sc[1] + li.of[1];
            z = psimp__io_le32s(p + 8) * li.sc[2] + li.of[2];
            if (!psimp__isfinite(x) || !psimp__isfinite(y) || !psimp__isfinite(z)) { b->skipped++; continue; }
            q = b->xyz + 3 * b->count;
            q[0] = x; q[1] = y; q[2] = z;
            b->cls[b->count++] = (uint8_t)cls;
        }
        s->pos += rows * li.reclen;
        done += rows;
    }
    return PSIMP_OK;
}

/* ---- entry points ---- */
PSIMP_API psimp_read_options psimp_read_options_default(void)
{
    psimp_read_options o;
    memset(&o, 0, sizeof(o));
    return o;
}

PSIMP_API void psimp_read_options_drop_las_class(psimp_read_options *opt, unsigned cls)
{
    if (opt && cls < 256) opt->las_drop_classes[cls >> 5] |= (uint32_t)1u << (cls & 31u);
}

/* Guesses the format from the first bytes: "ply", "LASF", a first statement that starts with a
 * letter (OBJ), else XYZ. */
static psimp_file_format psimp__io_sniff(psimp__io_src *s)
{
    const unsigned char *p;
    size_t n, i = 0;
    psimp__io_fill(s, 4);
    p = s->p + s->pos;
    n = s->len - s->pos;
    if (n >= 3 && memcmp(p, "ply", 3) == 0) return PSIMP_FORMAT_PLY;
    if (n >= 4 && memcmp(p, "LASF", 4) == 0) return PSIMP_FORMAT_LAS;
    if (n > 65536) n = 65536;
    while (i < n) { /* first statement that is not blank or a comment */
        while (i < n && (psimp__io_is_space(p[i]) || p[i] == '\n')) ++i;
        if (i < n && p[i] == '#') { while (i < n && p[i] != '\n') ++i; continue; }
        break;
    }
    /* OBJ statements start with a keyword (v, vn, f, g, mtllib, ...); XYZ lines with a number
     * (or nan / inf, which XYZ skips) */
    if (i < n && ((p[i] >= 'a' && p[i] <= 'z') || (p[i] >= 'A' && p[i] <= 'Z')) &&
        p[i] != 'n' && p[i] != 'N' && p[i] != 'i' && p[i] != 'I')
        return PSIMP_FORMAT_OBJ;
    return PSIMP_FORMAT_XYZ;
}

static psimp_result psimp__io_cloud_run(psimp__io_src *s, psimp_file_format fmt, const psimp_read_options *opt,
                                        psimp_pointcloud *out, psimp_diag *diag)
{
    psimp__io_pts b;
    psimp_result r;
    size_t skipped;
    memset(&b, 0, sizeof(b));
    b.ctx = opt->alloc_ctx;
    if (fmt == PSIMP_FORMAT_AUTO) fmt = psimp__io_sniff(s);
    switch (fmt) {
    case PSIMP_FORMAT_PLY: r = psimp__io_ply_read(s, opt->label_property, &b, NULL, diag); break;
    case PSIMP_FORMAT_OBJ: r = psimp__io_obj_read(s, &b, NULL, diag); break;
    case PSIMP_FORMAT_XYZ: r = psimp__io_xyz_read(s, &b, diag); break;
    case PSIMP_FORMAT_LAS: r = psimp__io_las_read(s, opt, &b, diag); break;
    default: r = psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "unknown file format"); break;
    }
    skipped = b.skipped;
    if (r == PSIMP_OK) r = psimp__io_pts_finish(&b, out);
    if (r == PSIMP_OK) {
        if (diag) diag->skipped = skipped;
        if (skipped)
            psimp__io_fail(diag, PSIMP_OK, 0, 0, "skipped %z points with a NaN or infinite coordinate", skipped);
        return PSIMP_OK;
    }
    if ((r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE) && diag && !diag->message[0])
        psimp__io_fail(diag, r, 0, psimp__io_offset(s), "out of memory reading a point cloud (byte %z)", psimp__io_offset(s));
    psimp__io_pts_free(&b);
    memset(out, 0, sizeof(*out));
    return r;
}

static psimp_result psimp__io_mesh_run(psimp__io_src *s, psimp_file_format fmt, void *ctx, psimp_mesh *out,
                                       psimp_diag *diag)
{
    psimp__io_msh m;
    psimp_result r;
    size_t skipped;
    memset(&m, 0, sizeof(m));
    m.ctx = ctx;
    m.cur_group = PSIMP_NONE;
    if (fmt == PSIMP_FORMAT_AUTO) fmt = psimp__io_sniff(s) == PSIMP_FORMAT_PLY ? PSIMP_FORMAT_PLY : PSIMP_FORMAT_OBJ;
    if (fmt == PSIMP_FORMAT_PLY) r = psimp__io_ply_read(s, NULL, NULL, &m, diag);
    else if (fmt == PSIMP_FORMAT_OBJ) r = psimp__io_obj_read(s, NULL, &m, diag);
    else r = psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 0, "meshes are read from PLY or OBJ only");
    skipped = m.skipped;
    if (r == PSIMP_OK) r = psimp__io_msh_finish(&m, out);
    if (r == PSIMP_OK) {
        if (diag) diag->skipped = skipped;
        if (skipped) psimp__io_fail(diag, PSIMP_OK, 0, 0, "skipped %z faces with fewer than 3 vertices", skipped);
        return PSIMP_OK;
    }
    if ((r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_TOO_LARGE) && diag && !diag->message[0])
        psimp__io_fail(diag, r, 0, psimp__io_offset(s), "out of memory reading a mesh (byte %z)", psimp__io_offset(s));
    psimp__io_msh_free(&m);
    memset(out, 0, sizeof(*out));
    return r;
}

PSIMP_API psimp_result psimp_pointcloud_read_memory(const void *data, size_t size, psimp_file_format format,
                                                    const psimp_read_options *opt, psimp_pointcloud *out,
                                                    psimp_diag *diag)
{
    psimp__io_src s;
    psimp_read_options def = psimp_read_options_default();
    psimp__io_diag_reset(diag);
    if (out) memset(out, 0, sizeof(*out));
    if (!out || (!data && size)) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    if (!opt) opt = &def;
    psimp__io_src_memory(&s, data, size, opt->alloc_ctx);
    return psimp__io_cloud_run(&s, format, opt, out, diag);
}

PSIMP_API psimp_result psimp_mesh_read_memory(const void *data, size_t size, psimp_file_format format,
                                              void *alloc_ctx, psimp_mesh *out, psimp_diag *diag)
{
    psimp__io_src s;
    psimp__io_diag_reset(diag);
    if (out) memset(out, 0, sizeof(*out));
    if (!out || (!data && size)) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    psimp__io_src_memory(&s, data, size, alloc_ctx);
    return psimp__io_mesh_run(&s, format, alloc_ctx, out, diag);
}

#ifndef POLYSIMP_NO_STDIO
/* 1 when path ends with ".ext" (case-insensitive). */
static int psimp__io_has_ext(const char *path, const char *ext)
{
    size_t n = strlen(path), e = strlen(ext), i;
    if (n < e + 1 || path[n - e - 1] != '.') return 0;
    for (i = 0; i < e; ++i) {
        char c = path[n - e + i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (c != ext[i]) return 0;
    }
    return 1;
}

PSIMP_API psimp_result psimp_pointcloud_load(const char *path, const psimp_read_options *opt,
                                             psimp_pointcloud *out, psimp_diag *diag)
{
    psimp__io_src s;
    psimp_read_options def = psimp_read_options_default();
    psimp_file_format fmt = PSIMP_FORMAT_AUTO;
    psimp_result r;
    psimp__io_diag_reset(diag);
    if (out) memset(out, 0, sizeof(*out));
    if (!out || !path) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    if (!opt) opt = &def;
    if (psimp__io_has_ext(path, "laz"))
        return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 0, "LAZ is compressed and not supported; decompress with laszip first");
    if (psimp__io_has_ext(path, "ply")) fmt = PSIMP_FORMAT_PLY;
    else if (psimp__io_has_ext(path, "obj")) fmt = PSIMP_FORMAT_OBJ;
    else if (psimp__io_has_ext(path, "xyz") || psimp__io_has_ext(path, "txt")) fmt = PSIMP_FORMAT_XYZ;
    else if (psimp__io_has_ext(path, "las")) fmt = PSIMP_FORMAT_LAS;
    r = psimp__io_src_open(&s, path, opt->alloc_ctx, diag);
    if (r == PSIMP_OK) r = psimp__io_cloud_run(&s, fmt, opt, out, diag);
    psimp__io_src_close(&s);
    return r;
}

PSIMP_API psimp_result psimp_mesh_load(const char *path, void *alloc_ctx, psimp_mesh *out, psimp_diag *diag)
{
    psimp__io_src s;
    psimp_file_format fmt = PSIMP_FORMAT_AUTO;
    psimp_result r;
    psimp__io_diag_reset(diag);
    if (out) memset(out, 0, sizeof(*out));
    if (!out || !path) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    if (psimp__io_has_ext(path, "ply")) fmt = PSIMP_FORMAT_PLY;
    else if (psimp__io_has_ext(path, "obj")) fmt = PSIMP_FORMAT_OBJ;
    r = psimp__io_src_open(&s, path, alloc_ctx, diag);
    if (r == PSIMP_OK) r = psimp__io_mesh_run(&s, fmt, alloc_ctx, out, diag);
    psimp__io_src_close(&s);
    return r;
}

/* Buffered binary/text output. */
typedef struct psimp__io_out {
    FILE *f;
    int err;
    size_t n;
    unsigned char buf[8192];
} psimp__io_out;

static void psimp__io_put(psimp__io_out *o, const void *data, size_t n)
{
    const unsigned char *p = PSIMP__CAST(const unsigned char *, data);
    while (n) {
        size_t a = sizeof(o->buf) - o->n;
        if (a > n) a = n;
        memcpy(o->buf + o->n, p, a);
        o->n += a;
        p += a;
        n -= a;
        if (o->n == sizeof(o->buf)) {
            if (fwrite(o->buf, 1, o->n, o->f) != o->n) o->err = 1;
            o->n = 0;
        }
    }
}
static void psimp__io_puts(psimp__io_out *o, const char *s) { psimp__io_put(o, s, strlen(s)); }
/* Writes n bytes of a host-order value in little-endian order. */
static void psimp__io_put_le(psimp__io_out *o, const void *v, size_t n)
{
    unsigned char b[8];
    size_t i;
    memcpy(b, v, n);
    if (!psimp__io_host_le())
        for (i = 0; i < n / 2; ++i) { unsigned char t = b[i]; b[i] = b[n - 1 - i]; b[n - 1 - i] = t; }
    psimp__io_put(o, b, n);
}
/* The writers below put `pre` (a separator) before each ASCII value. */
static void psimp__io_put_double(psimp__io_out *o, double v, int ascii, const char *pre)
{
    if (ascii) {
        char t[32];
        psimp__io_fmt_double(t, v);
        psimp__io_puts(o, pre);
        psimp__io_puts(o, t);
    } else {
        psimp__io_put_le(o, &v, 8);
    }
}
static void psimp__io_put_uint(psimp__io_out *o, unsigned long long v, const char *pre)
{
    char t[24];
    int i = (int)sizeof(t);
    do { t[--i] = (char)('0' + (int)(v % 10u)); v /= 10u; } while (v);
    psimp__io_puts(o, pre);
    psimp__io_put(o, t + i, sizeof(t) - (size_t)i);
}
static void psimp__io_put_int(psimp__io_out *o, long long v, const char *pre)
{
    if (v < 0) { psimp__io_puts(o, pre); psimp__io_put_uint(o, (unsigned long long)(-(v + 1)) + 1u, "-"); }
    else psimp__io_put_uint(o, (unsigned long long)v, pre);
}

static psimp_result psimp__io_out_open(psimp__io_out *o, const char *path, psimp_diag *diag)
{
    o->err = 0;
    o->n = 0;
    o->f = fopen(path, "wb");
    if (!o->f) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "cannot open '%s' for writing", path);
    return PSIMP_OK;
}
static psimp_result psimp__io_out_close(psimp__io_out *o, const char *path, psimp_diag *diag)
{
    if (o->n && fwrite(o->buf, 1, o->n, o->f) != o->n) o->err = 1;
    if (fclose(o->f) != 0) o->err = 1;
    o->f = NULL;
    if (o->err) return psimp__io_fail(diag, PSIMP_ERR_IO, 0, 0, "write to '%s' failed", path);
    return PSIMP_OK;
}

static void psimp__io_ply_head(psimp__io_out *o, int ascii, size_t nv)
{
    psimp__io_puts(o, ascii ? "ply\nformat ascii 1.0\n" : "ply\nformat binary_little_endian 1.0\n");
    psimp__io_puts(o, "comment written by polysimp.h\nelement vertex ");
    psimp__io_put_uint(o, nv, "");
    psimp__io_puts(o, "\n");
    psimp__io_puts(o, "property double x\nproperty double y\nproperty double z\n");
}

PSIMP_API psimp_result psimp_pointcloud_save_ply(const char *path, const psimp_pointcloud *cloud,
                                                 const uint8_t *rgb, int ascii, psimp_diag *diag)
{
    psimp__io_out *o;
    psimp_result r;
    size_t i, k;
    psimp__io_diag_reset(diag);
    if (!path || !cloud || (cloud->count && !cloud->xyz))
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    o = PSIMP__CAST(psimp__io_out *, psimp__alloc(cloud->alloc_ctx, sizeof(*o)));
    if (!o) return psimp__io_fail(diag, PSIMP_ERR_OUT_OF_MEMORY, 0, 0, "out of memory");
    r = psimp__io_out_open(o, path, diag);
    if (r) { psimp__free(cloud->alloc_ctx, o, sizeof(*o)); return r; }
    psimp__io_ply_head(o, ascii, cloud->count);
    if (cloud->normals) psimp__io_puts(o, "property double nx\nproperty double ny\nproperty double nz\n");
    if (rgb) psimp__io_puts(o, "property uchar red\nproperty uchar green\nproperty uchar blue\n");
    if (cloud->labels) psimp__io_puts(o, "property int label\n");
    if (cloud->classification) psimp__io_puts(o, "property uchar classification\n");
    psimp__io_puts(o, "end_header\n");
    for (i = 0; i < cloud->count && !o->err; ++i) {
        for (k = 0; k < 3; ++k) psimp__io_put_double(o, cloud->xyz[3 * i + k], ascii, k ? " " : "");
        if (cloud->normals) for (k = 0; k < 3; ++k) psimp__io_put_double(o, cloud->normals[3 * i + k], ascii, " ");
        if (rgb) {
            if (ascii) for (k = 0; k < 3; ++k) psimp__io_put_uint(o, rgb[3 * i + k], " ");
            else psimp__io_put(o, rgb + 3 * i, 3);
        }
        if (cloud->labels) {
            if (ascii) psimp__io_put_int(o, cloud->labels[i], " ");
            else psimp__io_put_le(o, &cloud->labels[i], 4);
        }
        if (cloud->classification) {
            if (ascii) psimp__io_put_uint(o, cloud->classification[i], " ");
            else psimp__io_put(o, &cloud->classification[i], 1);
        }
        if (ascii) psimp__io_puts(o, "\n");
    }
    r = psimp__io_out_close(o, path, diag);
    psimp__free(cloud->alloc_ctx, o, sizeof(*o));
    return r;
}

/* Checks offsets and indices before writing; returns the largest face size. */
static psimp_result psimp__io_mesh_check(const psimp_mesh *m, size_t *max_deg, psimp_diag *diag)
{
    size_t f, k;
    *max_deg = 0;
    if (m->vertex_count && !m->positions) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "mesh without positions");
    if (m->face_count && (!m->face_offsets || !m->face_indices))
        return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "mesh without face arrays");
    for (f = 0; f < m->face_count; ++f) {
        psimp_index a = m->face_offsets[f], b = m->face_offsets[f + 1];
        if (b < a) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, f, "face %z: offsets decrease", f);
        if (b - a > *max_deg) *max_deg = b - a;
        for (k = a; k < b; ++k)
            if (m->face_indices[k] >= m->vertex_count)
                return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, f, "face %z: vertex index out of range", f);
        if (m->face_group && m->face_group[f] >= m->group_count)
            return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, f, "face %z: group out of range", f);
    }
    return PSIMP_OK;
}

static void psimp__io_mesh_obj(psimp__io_out *o, const psimp_mesh *m)
{
    size_t v, f, k;
    psimp_index g = PSIMP_NONE;
    psimp__io_puts(o, "# written by polysimp.h\n");
    for (v = 0; v < m->vertex_count && !o->err; ++v) {
        psimp__io_puts(o, "v");
        for (k = 0; k < 3; ++k) psimp__io_put_double(o, m->positions[3 * v + k], 1, " ");
        psimp__io_puts(o, "\n");
    }
    for (f = 0; f < m->face_count && !o->err; ++f) {
        if (m->face_group && m->face_group[f] != g) {
            g = m->face_group[f];
            psimp__io_puts(o, "g ");
            if (m->groups[g].name[0]) {
                char name[65];
                size_t i, n = strlen(m->groups[g].name);
                if (n > 64) n = 64;
                memcpy(name, m->groups[g].name, n);
                name[n] = '\0';
                for (i = 0; i < n; ++i) if (name[i] == '\n' || name[i] == '\r') name[i] = '_';
                psimp__io_puts(o, name);
            } else {
                psimp__io_put_uint(o, g, "group_");
            }
            psimp__io_puts(o, "\n");
        }
        psimp__io_puts(o, "f");
        for (k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k)
            psimp__io_put_uint(o, (unsigned long long)m->face_indices[k] + 1u, " ");
        psimp__io_puts(o, "\n");
    }
}

static void psimp__io_mesh_ply(psimp__io_out *o, const psimp_mesh *m, int ascii, size_t max_deg)
{
    size_t v, f, k;
    int wide = max_deg > 255;
    psimp__io_ply_head(o, ascii, m->vertex_count);
    psimp__io_puts(o, "element face ");
    psimp__io_put_uint(o, m->face_count, "");
    psimp__io_puts(o, wide ? "\nproperty list uint int vertex_indices\nend_header\n"
                           : "\nproperty list uchar int vertex_indices\nend_header\n");
    for (v = 0; v < m->vertex_count && !o->err; ++v) {
        for (k = 0; k < 3; ++k) psimp__io_put_double(o, m->positions[3 * v + k], ascii, k ? " " : "");
        if (ascii) psimp__io_puts(o, "\n");
    }
    for (f = 0; f < m->face_count && !o->err; ++f) {
        uint32_t n = m->face_offsets[f + 1] - m->face_offsets[f];
        if (ascii) psimp__io_put_uint(o, n, "");
        else if (wide) psimp__io_put_le(o, &n, 4);
        else { unsigned char c = (unsigned char)n; psimp__io_put(o, &c, 1); }
        for (k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k) {
            int32_t ix = (int32_t)m->face_indices[k];
            if (ascii) psimp__io_put_uint(o, m->face_indices[k], " ");
            else psimp__io_put_le(o, &ix, 4);
        }
        if (ascii) psimp__io_puts(o, "\n");
    }
}

PSIMP_API psimp_result psimp_mesh_save(const char *path, const psimp_mesh *mesh, int ascii_ply, psimp_diag *diag)
{
    psimp__io_out *o;
    psimp_result r;
    size_t max_deg;
    int obj;
    psimp__io_diag_reset(diag);
    if (!path || !mesh) return psimp__io_fail(diag, PSIMP_ERR_INVALID_ARGUMENT, 0, 0, "NULL argument");
    obj = psimp__io_has_ext(path, "obj");
    if (!obj && !psimp__io_has_ext(path, "ply"))
        return psimp__io_fail(diag, PSIMP_ERR_UNSUPPORTED, 0, 0, "mesh files are written as .obj or .ply");
    r = psimp__io_mesh_check(mesh, &max_deg, diag);
    if (r) return r;
    if (mesh->vertex_count > (size_t)0x7FFFFFFF)
        return psimp__io_fail(diag, PSIMP_ERR_TOO_LARGE, 0, 0, "too many vertices for int indices");
    o = PSIMP__CAST(psimp__io_out *, psimp__alloc(mesh->alloc_ctx, sizeof(*o)));
    if (!o) return psimp__io_fail(diag, PSIMP_ERR_OUT_OF_MEMORY, 0, 0, "out of memory");
    r = psimp__io_out_open(o, path, diag);
    if (r == PSIMP_OK) {
        if (obj) psimp__io_mesh_obj(o, mesh);
        else psimp__io_mesh_ply(o, mesh, ascii_ply, max_deg);
        r = psimp__io_out_close(o, path, diag);
    }
    psimp__free(mesh->alloc_ctx, o, sizeof(*o));
    return r;
}
#endif /* POLYSIMP_NO_STDIO */

/* =========================================================================
 * >>cloud   kd-tree, normals, plane detection by region growing          [impl]
 * =========================================================================
 * The kd-tree is implicit and balanced: node i has children 2i+1 and 2i+2, splits at the median
 * (ties by input index) along the widest axis of the node's box, leaves at one depth. Detection
 * uses a column grid instead (measured faster, see below) and works in grid order (neighbours
 * are close in memory), mapping labels back at the end.
 * Decisions where the paper is silent: point normals are PCA over the point and its k neighbours;
 * the seed planarity score is lambda0 / (lambda0 + lambda1 + lambda2); a region is refitted when
 * its size doubles and once more when its growth stops (then the growth resumes); regions below
 * min_region_size give their points back (default 2 (k + 1): smaller ones never refitted their
 * seed's plane); a seed whose own neighbourhood does not fit a plane within the threshold starts
 * no region (vegetation); facades (normal within 30 degrees of horizontal) have their own noise
 * figure and thresholds, and an established facade region accepts point normals up to 45 degrees
 * off (rough facades have heavy-tailed normals; the distance test holds the region to its slab,
 * and its neighbours, the ground and other walls, are near 90 degrees away; roofs keep the tight
 * test, which is what stops growth across a low ridge); after the growth, unassigned points
 * within a neighbouring region's threshold of its plane join it without a normal test (their
 * normals were spoilt by another surface nearby: the foot and top of a sparse facade); two
 * regions are adjacent when at least min_adjacency points either lie in one and have a kNN
 * neighbour in the other, or lie in none and have kNN neighbours in both (the unassigned strip
 * along a ridge, where PCA normals blend); adjacent coplanar regions then merge
 * (psimp__cloud_merge: a noisy facade grows in fragments). */

#define PSIMP__CLOUD_LEAF 8
#define PSIMP__CLOUD_KMAX 64
#define PSIMP__CLOUD_PI 3.14159265358979323846

/* ---- kd-tree ---- */

static int psimp__cloud_less(const double *p, const psimp_index *ord, size_t a, size_t b, int ax)
{
    double va = p[3 * a + (size_t)ax], vb = p[3 * b + (size_t)ax];
    return va < vb || (va == vb && ord[a] < ord[b]);
}
static void psimp__cloud_swap(double *p, psimp_index *ord, size_t a, size_t b)
{
    double t0 = p[3 * a], t1 = p[3 * a + 1], t2 = p[3 * a + 2];
    psimp_index t = ord[a];
    p[3 * a] = p[3 * b]; p[3 * a + 1] = p[3 * b + 1]; p[3 * a + 2] = p[3 * b + 2];
    p[3 * b] = t0; p[3 * b + 1] = t1; p[3 * b + 2] = t2;
    ord[a] = ord[b]; ord[b] = t;
}
/* Quickselect: afterwards [lo, mid) < mid <= (mid, hi) in (coordinate, input index) order. */
static void psimp__cloud_select(double *p, psimp_index *ord, size_t lo, size_t hi, size_t mid, int ax)
{
    while (hi - lo > 1) {
        size_t m = lo + (hi - lo) / 2, last = hi - 1, piv, store, i;
        /* median of three as pivot, moved to the end */
        if (psimp__cloud_less(p, ord, m, lo, ax)) psimp__cloud_swap(p, ord, m, lo);
        if (psimp__cloud_less(p, ord, last, lo, ax)) psimp__cloud_swap(p, ord, last, lo);
        if (psimp__cloud_less(p, ord, m, last, ax)) psimp__cloud_swap(p, ord, m, last);
        piv = last;
        store = lo;
        for (i = lo; i < last; ++i)
            if (psimp__cloud_less(p, ord, i, piv, ax)) psimp__cloud_swap(p, ord, i, store++);
        psimp__cloud_swap(p, ord, store, last);
        if (store == mid) return;
        if (mid < store) hi = store; else lo = store + 1;
    }
}
static void psimp__cloud_build_rec(psimp_kdtree *t, size_t node, size_t lo, size_t hi, int depth)
{
    double mn[3], mx[3], best = -1.0;
    size_t i, mid = lo + (hi - lo) / 2;
    int ax = 0, a;
    if (depth == t->depth) return;
    for (a = 0; a < 3; ++a) { mn[a] = t->points[3 * lo + (size_t)a]; mx[a] = mn[a]; }
    for (i = lo; i < hi; ++i)
        for (a = 0; a < 3; ++a) {
            double v = t->points[3 * i + (size_t)a];
            if (v < mn[a]) mn[a] = v;
            if (v > mx[a]) mx[a] = v;
        }
    for (a = 0; a < 3; ++a) if (mx[a] - mn[a] > best) { best = mx[a] - mn[a]; ax = a; }
    psimp__cloud_select(t->points, t->order, lo, hi, mid, ax);
    t->axis[node] = (unsigned char)ax;
    t->split[node] = t->points[3 * mid + (size_t)ax];
    psimp__cloud_build_rec(t, 2 * node + 1, lo, mid, depth + 1);
    psimp__cloud_build_rec(t, 2 * node + 2, mid, hi, depth + 1);
}

PSIMP_API void psimp_kdtree_free(psimp_kdtree *t)
{
    if (!t) return;
    psimp__free(t->alloc_ctx, t->points, t->count * 3 * sizeof(double));
    psimp__free(t->alloc_ctx, t->order, t->count * sizeof(psimp_index));
    psimp__free(t->alloc_ctx, t->split, t->node_count * sizeof(double));
    psimp__free(t->alloc_ctx, t->axis, t->node_count);
    t->points = NULL; t->order = NULL; t->split = NULL; t->axis = NULL;
    t->count = 0; t->node_count = 0; t->depth = 0;
}

PSIMP_API psimp_result psimp_kdtree_build(const double *xyz, size_t count, void *alloc_ctx, psimp_kdtree *out)
{
    size_t i, leaves = 1;
    double c[3] = {0.0, 0.0, 0.0};
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    out->alloc_ctx = alloc_ctx;
    if (count == 0) return PSIMP_OK;
    if (!xyz) return PSIMP_ERR_INVALID_ARGUMENT;
    if (count >= (size_t)PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
    for (i = 0; i < 3 * count; ++i) {
        if (!psimp__isfinite(xyz[i])) return PSIMP_ERR_NONFINITE;
        c[i % 3] += xyz[i];
    }
    for (i = 0; i < 3; ++i) out->centre[i] = c[i] / (double)count;
    while ((count + leaves - 1) / leaves > PSIMP__CLOUD_LEAF) { leaves *= 2; out->depth++; }
    out->node_count = leaves - 1;
    out->points = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, count, 3 * sizeof(double)));
    out->order = PSIMP__CAST(psimp_index *, psimp__alloc_array(alloc_ctx, count, sizeof(psimp_index)));
    if (out->node_count) {
        out->split = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, out->node_count, sizeof(double)));
        out->axis = PSIMP__CAST(unsigned char *, psimp__alloc(alloc_ctx, out->node_count));
    }
    out->count = count;
    if (!out->points || !out->order || (out->node_count && (!out->split || !out->axis))) {
        psimp_kdtree_free(out);
        memset(out, 0, sizeof *out);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < count; ++i) {
        out->points[3 * i] = xyz[3 * i] - out->centre[0];
        out->points[3 * i + 1] = xyz[3 * i + 1] - out->centre[1];
        out->points[3 * i + 2] = xyz[3 * i + 2] - out->centre[2];
        out->order[i] = (psimp_index)i;
    }
    psimp__cloud_build_rec(out, 0, 0, count, 0);
    return PSIMP_OK;
}

/* A bounded sorted list of the best candidates (tree positions), nearest first. */
typedef struct psimp__cloud_knn {
    size_t k, n;
    double *d2;
    psimp_index *pos;
    const psimp_index *order;
} psimp__cloud_knn;

static inline void psimp__cloud_knn_insert(psimp__cloud_knn *h, double d2, psimp_index pos)
{
    size_t i;
    if (h->n == h->k) {
        double w = h->d2[h->n - 1];
        if (d2 > w || (d2 == w && h->order[pos] > h->order[h->pos[h->n - 1]])) return;
        i = h->n - 1;
    } else {
        i = h->n++;
    }
    while (i > 0 && (h->d2[i - 1] > d2 || (h->d2[i - 1] == d2 && h->order[h->pos[i - 1]] > h->order[pos]))) {
        h->d2[i] = h->d2[i - 1];
        h->pos[i] = h->pos[i - 1];
        --i;
    }
    h->d2[i] = d2;
    h->pos[i] = pos;
}

/* Descent with the incremental distance of q to the node's cell (Arya and Mount): rd is the
 * squared distance to the cell, off[] its per-axis offsets. */
static void psimp__cloud_knn_rec(const psimp_kdtree *t, size_t node, size_t lo, size_t hi, int depth,
                                 const double *q, psimp__cloud_knn *h, double rd, double *off)
{
    size_t mid, i, near_node, far_node, nlo, nhi, flo, fhi;
    double diff, old, frd;
    int ax;
    if (depth == t->depth) {
        for (i = lo; i < hi; ++i) {
            const double *p = t->points + 3 * i;
            double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2], d2 = dx * dx + dy * dy + dz * dz;
            if (h->n < h->k || d2 <= h->d2[h->n - 1]) psimp__cloud_knn_insert(h, d2, (psimp_index)i);
        }
        return;
    }
    mid = lo + (hi - lo) / 2;
    ax = t->axis[node];
    diff = q[ax] - t->split[node];
    if (diff < 0.0) { near_node = 2 * node + 1; nlo = lo; nhi = mid; far_node = 2 * node + 2; flo = mid; fhi = hi; }
    else { near_node = 2 * node + 2; nlo = mid; nhi = hi; far_node = 2 * node + 1; flo = lo; fhi = mid; }
    psimp__cloud_knn_rec(t, near_node, nlo, nhi, depth + 1, q, h, rd, off);
    old = off[ax];
    frd = rd - old * old + diff * diff;
    if (h->n < h->k || frd <= h->d2[h->n - 1]) {
        off[ax] = diff;
        psimp__cloud_knn_rec(t, far_node, flo, fhi, depth + 1, q, h, frd, off);
        off[ax] = old;
    }
}

/* k nearest tree positions of q (tree frame, i.e. minus centre); k <= PSIMP__CLOUD_KMAX + 1. */
static size_t psimp__cloud_knn_local(const psimp_kdtree *t, const double *q, size_t k, psimp_index *pos, double *d2)
{
    psimp__cloud_knn h;
    double off[3] = {0.0, 0.0, 0.0};
    if (t->count == 0 || k == 0) return 0;
    h.k = k; h.n = 0; h.d2 = d2; h.pos = pos; h.order = t->order;
    psimp__cloud_knn_rec(t, 0, 0, t->count, 0, q, &h, 0.0, off);
    return h.n;
}

PSIMP_API size_t psimp_kdtree_knn(const psimp_kdtree *t, const double q[3], size_t k,
                                  psimp_index *out_index, double *out_dist2)
{
    double ql[3], d2buf[PSIMP__CLOUD_KMAX + 1];
    psimp_index posbuf[PSIMP__CLOUD_KMAX + 1];
    size_t n, i;
    if (!t || !q || !out_index || t->count == 0 || k == 0) return 0;
    ql[0] = q[0] - t->centre[0]; ql[1] = q[1] - t->centre[1]; ql[2] = q[2] - t->centre[2];
    if (k > t->count) k = t->count;
    if (k <= PSIMP__CLOUD_KMAX + 1) {
        n = psimp__cloud_knn_local(t, ql, k, posbuf, d2buf);
        for (i = 0; i < n; ++i) {
            out_index[i] = t->order[posbuf[i]];
            if (out_dist2) out_dist2[i] = d2buf[i];
        }
        return n;
    }
    { /* large k: the caller's arrays are the heap (distances need somewhere to live) */
        psimp__cloud_knn h;
        double *d2 = out_dist2, off[3] = {0.0, 0.0, 0.0};
        if (!d2) return 0; /* documented: large k needs out_dist2 */
        h.k = k; h.n = 0; h.d2 = d2; h.pos = out_index; h.order = t->order;
        psimp__cloud_knn_rec(t, 0, 0, t->count, 0, ql, &h, 0.0, off);
        for (i = 0; i < h.n; ++i) out_index[i] = t->order[out_index[i]];
        return h.n;
    }
}

static size_t psimp__cloud_radius_rec(const psimp_kdtree *t, size_t node, size_t lo, size_t hi, int depth,
                                      const double *q, double r2, double r, psimp_index *out, size_t cap, size_t n)
{
    size_t mid, i;
    double diff;
    if (depth == t->depth) {
        for (i = lo; i < hi; ++i) {
            const double *p = t->points + 3 * i;
            double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
            if (dx * dx + dy * dy + dz * dz <= r2) {
                if (n < cap) out[n] = t->order[i];
                n++;
            }
        }
        return n;
    }
    mid = lo + (hi - lo) / 2;
    diff = q[t->axis[node]] - t->split[node];
    if (diff <= r) n = psimp__cloud_radius_rec(t, 2 * node + 1, lo, mid, depth + 1, q, r2, r, out, cap, n);
    if (diff >= -r) n = psimp__cloud_radius_rec(t, 2 * node + 2, mid, hi, depth + 1, q, r2, r, out, cap, n);
    return n;
}

PSIMP_API size_t psimp_kdtree_radius(const psimp_kdtree *t, const double q[3], double radius,
                                     psimp_index *out_index, size_t cap)
{
    double ql[3];
    if (!t || !q || t->count == 0 || !(radius >= 0.0)) return 0;
    if (!out_index) cap = 0;
    ql[0] = q[0] - t->centre[0]; ql[1] = q[1] - t->centre[1]; ql[2] = q[2] - t->centre[2];
    return psimp__cloud_radius_rec(t, 0, 0, t->count, 0, ql, radius * radius, radius, out_index, cap, 0);
}

/* ---- PCA ---- */

/* Eigen-decomposition of the symmetric 3x3 matrix c = (xx, xy, xz, yy, yz, zz) by cyclic Jacobi:
 * w ascending, v[i] the unit eigenvector of w[i]. Deterministic and robust near degeneracy. */
static void psimp__cloud_eigen3(const double c[6], double w[3], double v[3][3])
{
    double a[3][3], V[3][3];
    int sweep, p, q, k, i, j;
    static const int P[3] = {0, 0, 1}, Q[3] = {1, 2, 2};
    a[0][0] = c[0]; a[0][1] = a[1][0] = c[1]; a[0][2] = a[2][0] = c[2];
    a[1][1] = c[3]; a[1][2] = a[2][1] = c[4]; a[2][2] = c[5];
    for (i = 0; i < 3; ++i) for (j = 0; j < 3; ++j) V[i][j] = i == j ? 1.0 : 0.0;
    for (sweep = 0; sweep < 32; ++sweep) {
        double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        double dia = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if (off <= 1e-30 * dia || off == 0.0) break;
        for (k = 0; k < 3; ++k) {
            double apq, theta, t, cs, sn, tau;
            p = P[k]; q = Q[k];
            apq = a[p][q];
            if (apq == 0.0) continue;
            theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            if (fabs(theta) > 1e150) t = 0.5 / theta;
            else t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
            cs = 1.0 / sqrt(t * t + 1.0);
            sn = t * cs;
            tau = sn / (1.0 + cs);
            a[p][p] -= t * apq;
            a[q][q] += t * apq;
            a[p][q] = a[q][p] = 0.0;
            for (i = 0; i < 3; ++i) {
                double aip, aiq, vip, viq;
                if (i != p && i != q) {
                    aip = a[i][p]; aiq = a[i][q];
                    a[i][p] = a[p][i] = aip - sn * (aiq + tau * aip);
                    a[i][q] = a[q][i] = aiq + sn * (aip - tau * aiq);
                }
                vip = V[i][p]; viq = V[i][q];
                V[i][p] = vip - sn * (viq + tau * vip);
                V[i][q] = viq + sn * (vip - tau * viq);
            }
        }
    }
    {   /* sort ascending, eigenvectors are V's columns */
        int idx[3] = {0, 1, 2}, t;
        for (i = 0; i < 2; ++i)
            for (j = 0; j < 2 - i; ++j)
                if (a[idx[j]][idx[j]] > a[idx[j + 1]][idx[j + 1]]) { t = idx[j]; idx[j] = idx[j + 1]; idx[j + 1] = t; }
        for (i = 0; i < 3; ++i) {
            double nrm;
            w[i] = a[idx[i]][idx[i]];
            for (j = 0; j < 3; ++j) v[i][j] = V[j][idx[i]];
            nrm = sqrt(v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2]);
            if (nrm > 0.0) for (j = 0; j < 3; ++j) v[i][j] /= nrm;
        }
    }
}

/* Smallest eigenpair of the symmetric 3x3 matrix c (positive semi-definite, a covariance):
 * the smallest root of the characteristic cubic by Newton's method from 0, the other two from
 * the remaining quadratic, and the eigenvector from the largest cross product of two rows of
 * c - w0 I. Left of its smallest root the cubic x^3 - t2 x^2 + t1 x - t0 is increasing and
 * concave, so the iterates rise monotonically to it (a few steps: the first is already within
 * w0^2 / w1 of it for a flat neighbourhood). Measured 2x faster than the trigonometric closed
 * form it replaced and ~10x faster than Jacobi; used for the per-point normals. Returns 0 when
 * ill-conditioned (the caller then uses Jacobi). w: eigenvalues ascending. */
static int psimp__cloud_eigen3_fast(const double c[6], double w[3], double *v0)
{
    double t2 = c[0] + c[3] + c[5];
    double t1 = c[0] * c[3] - c[1] * c[1] + c[0] * c[5] - c[2] * c[2] + c[3] * c[5] - c[4] * c[4];
    double t0 = c[0] * (c[3] * c[5] - c[4] * c[4]) - c[1] * (c[1] * c[5] - c[4] * c[2]) + c[2] * (c[1] * c[4] - c[3] * c[2]);
    double m[3][3], x[3][3], best = 0.0, n2, scale, r = 0.0, sm, pr, disc;
    int i, bi = 0;
    if (!(t2 > 0.0) || !psimp__isfinite(t0) || !psimp__isfinite(t1)) return 0;
    if (t0 < 0.0) t0 = 0.0;
    for (i = 0; i < 32; ++i) {
        double f = ((r - t2) * r + t1) * r - t0, d = (3.0 * r - 2.0 * t2) * r + t1, nr;
        if (!(d > 0.0)) break;
        nr = r - f / d;
        if (!(nr > r)) break;
        r = nr;
    }
    if (i == 32) return 0; /* slow convergence: a (near) double root */
    w[0] = r;
    sm = t2 - r; pr = t1 - r * sm; disc = sm * sm - 4.0 * pr;
    w[2] = 0.5 * (sm + (disc > 0.0 ? sqrt(disc) : 0.0));
    w[1] = sm - w[2];
    m[0][0] = c[0] - w[0]; m[0][1] = c[1]; m[0][2] = c[2];
    m[1][0] = c[1]; m[1][1] = c[3] - w[0]; m[1][2] = c[4];
    m[2][0] = c[2]; m[2][1] = c[4]; m[2][2] = c[5] - w[0];
    for (i = 0; i < 3; ++i) {
        const double *a = m[i], *d = m[(i + 1) % 3];
        x[i][0] = a[1] * d[2] - a[2] * d[1]; x[i][1] = a[2] * d[0] - a[0] * d[2]; x[i][2] = a[0] * d[1] - a[1] * d[0];
        n2 = x[i][0] * x[i][0] + x[i][1] * x[i][1] + x[i][2] * x[i][2];
        if (n2 > best) { best = n2; bi = i; }
    }
    scale = (w[2] - w[0]) * (w[1] - w[0]);
    /* near a double or triple root Newton stops ~sqrt(eps) or ~cbrt(eps) short: demand a gap well
     * above that, which also bounds the eigenvector's error (~eps w2 / gap) */
    if (!(best > 1e-12 * scale * scale) || !(w[1] - w[0] > 1e-4 * (w[2] > 0.0 ? w[2] : 1.0))) return 0;
    n2 = sqrt(best);
    v0[0] = x[bi][0] / n2; v0[1] = x[bi][1] / n2; v0[2] = x[bi][2] / n2;
    return 1;
}

/* Running sums for a plane fit, relative to an origin o (cancellation stays small). */
typedef struct psimp__cloud_acc { double o[3], n, s[3], ss[6]; } psimp__cloud_acc;

static void psimp__cloud_acc_init(psimp__cloud_acc *a, const double *o)
{
    memset(a, 0, sizeof *a);
    a->o[0] = o[0]; a->o[1] = o[1]; a->o[2] = o[2];
}
static inline void psimp__cloud_acc_add(psimp__cloud_acc *a, const double *p)
{
    double x = p[0] - a->o[0], y = p[1] - a->o[1], z = p[2] - a->o[2];
    a->n += 1.0;
    a->s[0] += x; a->s[1] += y; a->s[2] += z;
    a->ss[0] += x * x; a->ss[1] += x * y; a->ss[2] += x * z;
    a->ss[3] += y * y; a->ss[4] += y * z; a->ss[5] += z * z;
}
/* Least-squares plane: unit normal (sign of `hint`), centroid; returns lambda0/(sum), or 1 when
 * degenerate; w (may be NULL) gets the eigenvalues (variances, m^2). */
static double psimp__cloud_acc_fit(const psimp__cloud_acc *a, const double *hint, double *nrm, double *cen, double *w)
{
    double m[3], c[6], ww[3], v[3][3], sum, h[3] = {0.0, 0.0, 1.0};
    int i;
    if (hint) { h[0] = hint[0]; h[1] = hint[1]; h[2] = hint[2]; } /* hint may alias nrm */
    if (a->n <= 0.0) return 1.0;
    for (i = 0; i < 3; ++i) m[i] = a->s[i] / a->n;
    c[0] = a->ss[0] / a->n - m[0] * m[0]; c[1] = a->ss[1] / a->n - m[0] * m[1];
    c[2] = a->ss[2] / a->n - m[0] * m[2]; c[3] = a->ss[3] / a->n - m[1] * m[1];
    c[4] = a->ss[4] / a->n - m[1] * m[2]; c[5] = a->ss[5] / a->n - m[2] * m[2];
    psimp__cloud_eigen3(c, ww, v);
    for (i = 0; i < 3; ++i) cen[i] = a->o[i] + m[i];
    if (w) { w[0] = ww[0]; w[1] = ww[1]; w[2] = ww[2]; }
    sum = ww[0] + ww[1] + ww[2];
    if (!(sum > 0.0) || ww[1] <= 1e-12 * sum) { /* a point or a line: no plane */
        nrm[0] = h[0]; nrm[1] = h[1]; nrm[2] = h[2];
        return 1.0;
    }
    for (i = 0; i < 3; ++i) nrm[i] = v[0][i];
    if (hint && nrm[0] * h[0] + nrm[1] * h[1] + nrm[2] * h[2] < 0.0)
        for (i = 0; i < 3; ++i) nrm[i] = -nrm[i];
    return ww[0] > 0.0 ? ww[0] / sum : 0.0;
}

/* ---- column grid (the index of the detection pipeline) ----
 * Measured on 0.2 M airborne points, k = 10: the kd-tree above needs ~1.2 us a query (~100
 * distances) plus its build; square xy columns of side ~ the radius of k points, each sorted by
 * z and scanned outwards from the query's z, need a third of the distances and no tree. Exact
 * kNN with the kd-tree's tie rule (distance, then input index). */
typedef struct psimp__cloud_grid {
    size_t count, nx, ny;
    double *points;          /* 3 * count, grid order (rows of columns, z within a column), minus centre */
    psimp_index *order;      /* grid position -> input index */
    psimp_index *start;      /* nx * ny + 1 column starts */
    double centre[3], x0, y0, cell;
    void *ctx;
} psimp__cloud_grid;

static void psimp__cloud_grid_free(psimp__cloud_grid *g)
{
    psimp__free(g->ctx, g->points, g->count * 3 * sizeof(double));
    psimp__free(g->ctx, g->order, g->count * sizeof(psimp_index));
    if (g->start) psimp__free(g->ctx, g->start, (g->nx * g->ny + 1) * sizeof(psimp_index));
    g->points = NULL; g->order = NULL; g->start = NULL;
}

static size_t psimp__cloud_grid_col(const psimp__cloud_grid *g, double x, double y)
{
    double fx = (x - g->x0) / g->cell, fy = (y - g->y0) / g->cell;
    size_t ix = fx <= 0.0 ? 0 : (size_t)fx, iy = fy <= 0.0 ? 0 : (size_t)fy;
    if (ix >= g->nx) ix = g->nx - 1;
    if (iy >= g->ny) iy = g->ny - 1;
    return iy * g->nx + ix;
}

/* Allocates the column starts for cell size c and counts points per column (start[col + 1]);
 * returns the number of occupied columns, or 0 when out of memory. */
static size_t psimp__cloud_grid_count(psimp__cloud_grid *g, const double *xyz, size_t n, double c, double w, double h)
{
    size_t i, occ = 0, cells;
    if (g->start) psimp__free(g->ctx, g->start, (g->nx * g->ny + 1) * sizeof(psimp_index));
    g->cell = c;
    g->nx = (size_t)(w / c) + 1;
    g->ny = (size_t)(h / c) + 1;
    cells = g->nx * g->ny;
    g->start = PSIMP__CAST(psimp_index *, psimp__calloc_array(g->ctx, cells + 1, sizeof(psimp_index)));
    if (!g->start) return 0;
    for (i = 0; i < n; ++i) {
        size_t col = psimp__cloud_grid_col(g, xyz[3 * i] - g->centre[0], xyz[3 * i + 1] - g->centre[1]);
        if (g->start[col + 1]++ == 0) occ++;
    }
    return occ;
}

typedef struct psimp__cloud_zctx { const double *xyz; } psimp__cloud_zctx;
static int psimp__cloud_cmp_z(const void *a, const void *b, void *ctx)
{
    const double *xyz = PSIMP__CAST(const psimp__cloud_zctx *, ctx)->xyz;
    psimp_index x = *PSIMP__CAST(const psimp_index *, a), y = *PSIMP__CAST(const psimp_index *, b);
    double zx = xyz[3 * (size_t)x + 2], zy = xyz[3 * (size_t)y + 2];
    if (zx != zy) return zx < zy ? -1 : 1;
    return x < y ? -1 : x > y ? 1 : 0;
}

/* Builds the grid over xyz (n < 2^32 - 1, n > 0); PSIMP_ERR_NONFINITE on a NaN or infinity. */
static psimp_result psimp__cloud_grid_build(psimp__cloud_grid *g, const double *xyz, size_t n, size_t k)
{
    double mn[2], mx[2], c, w, h, cmin;
    size_t i, round, occ, cells;
    psimp__cloud_zctx zc;
    zc.xyz = xyz;
    memset(g->centre, 0, sizeof g->centre);
    for (i = 0; i < n; ++i) { g->centre[0] += xyz[3 * i]; g->centre[1] += xyz[3 * i + 1]; g->centre[2] += xyz[3 * i + 2]; }
    /* a NaN or an infinity makes its sum non-finite: one pass serves both (the exact scan runs
     * only then, as a sum can also overflow) */
    if (!psimp__isfinite(g->centre[0] + g->centre[1] + g->centre[2]))
        for (i = 0; i < 3 * n; ++i) if (!psimp__isfinite(xyz[i])) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < 3; ++i) g->centre[i] /= (double)n;
    mn[0] = mx[0] = xyz[0] - g->centre[0]; mn[1] = mx[1] = xyz[1] - g->centre[1];
    for (i = 0; i < n; ++i) {
        double x = xyz[3 * i] - g->centre[0], y = xyz[3 * i + 1] - g->centre[1];
        if (x < mn[0]) mn[0] = x;
        if (x > mx[0]) mx[0] = x;
        if (y < mn[1]) mn[1] = y;
        if (y > mx[1]) mx[1] = y;
    }
    g->x0 = mn[0]; g->y0 = mn[1];
    w = mx[0] - mn[0]; h = mx[1] - mn[1];
    cmin = sqrt(w * h / (4.0 * (double)n + 1024.0));
    if (w / 1e6 > cmin) cmin = w / 1e6; /* keeps nx, ny finite for line-like clouds */
    if (h / 1e6 > cmin) cmin = h / 1e6;
    c = sqrt((w > 0.0 ? w : 1.0) * (h > 0.0 ? h : 1.0) / (double)n);
    if (c < cmin) c = cmin;
    if (!(c > 0.0)) c = 1.0;
    for (round = 0; round < 3; ++round) {
        occ = psimp__cloud_grid_count(g, xyz, n, c, w, h);
        if (!occ) return PSIMP_ERR_OUT_OF_MEMORY;
        if (round == 2) break;
        /* radius of k points at the density over the occupied area */
        c = sqrt((double)k * (double)occ * c * c / (PSIMP__CLOUD_PI * (double)n));
        if (c < cmin) c = cmin;
        if (!(c > 0.0)) c = g->cell;
    }
    cells = g->nx * g->ny;
    for (i = 0; i < cells; ++i) g->start[i + 1] += g->start[i];
    g->order = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, n, sizeof(psimp_index)));
    g->points = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, n, 3 * sizeof(double)));
    if (!g->order || !g->points) return PSIMP_ERR_OUT_OF_MEMORY;
    g->count = n;
    for (i = 0; i < n; ++i) { /* scatter; start[col] is the next free slot, restored below */
        size_t col = psimp__cloud_grid_col(g, xyz[3 * i] - g->centre[0], xyz[3 * i + 1] - g->centre[1]);
        g->order[g->start[col]++] = (psimp_index)i;
    }
    for (i = cells; i > 0; --i) g->start[i] = g->start[i - 1];
    g->start[0] = 0;
    for (i = 0; i < cells; ++i) {
        size_t lo = g->start[i], hi = g->start[i + 1], a, b;
        if (hi - lo > 32) {
            if (psimp__sort(g->ctx, g->order + lo, hi - lo, sizeof(psimp_index), psimp__cloud_cmp_z, &zc) != PSIMP_OK)
                return PSIMP_ERR_OUT_OF_MEMORY;
            continue;
        }
        for (a = lo + 1; a < hi; ++a) {
            psimp_index v = g->order[a];
            for (b = a; b > lo && psimp__cloud_cmp_z(&g->order[b - 1], &v, &zc) > 0; --b)
                g->order[b] = g->order[b - 1];
            g->order[b] = v;
        }
    }
    for (i = 0; i < n; ++i) {
        const double *p = xyz + 3 * (size_t)g->order[i];
        g->points[3 * i] = p[0] - g->centre[0];
        g->points[3 * i + 1] = p[1] - g->centre[1];
        g->points[3 * i + 2] = p[2] - g->centre[2];
    }
    return PSIMP_OK;
}

/* Scans column col outwards from q's z; skips it when its xy box is beyond the current worst. */
static void psimp__cloud_grid_scan(const psimp__cloud_grid *g, size_t ix, size_t iy, const double *q, psimp__cloud_knn *h)
{
    size_t col = iy * g->nx + ix, lo = g->start[col], hi = g->start[col + 1], a, b, m;
    double bx0 = g->x0 + (double)ix * g->cell, by0 = g->y0 + (double)iy * g->cell, dx = 0.0, dy = 0.0;
    const double *P = g->points;
    if (lo == hi) return;
    if (q[0] < bx0) dx = bx0 - q[0]; else if (q[0] > bx0 + g->cell) dx = q[0] - bx0 - g->cell;
    if (q[1] < by0) dy = by0 - q[1]; else if (q[1] > by0 + g->cell) dy = q[1] - by0 - g->cell;
    if (h->n == h->k && dx * dx + dy * dy > h->d2[h->n - 1]) return;
    a = lo; b = hi; /* first position with z >= q z */
    while (a < b) { m = a + (b - a) / 2; if (P[3 * m + 2] < q[2]) a = m + 1; else b = m; }
    for (m = a; m < hi; ++m) {
        double ex = P[3 * m] - q[0], ey = P[3 * m + 1] - q[1], ez = P[3 * m + 2] - q[2], d2;
        if (h->n == h->k && ez * ez > h->d2[h->n - 1]) break;
        d2 = ex * ex + ey * ey + ez * ez;
        if (h->n < h->k || d2 <= h->d2[h->n - 1]) psimp__cloud_knn_insert(h, d2, (psimp_index)m);
    }
    for (m = a; m > lo; --m) {
        double ex = P[3 * (m - 1)] - q[0], ey = P[3 * (m - 1) + 1] - q[1], ez = P[3 * (m - 1) + 2] - q[2], d2;
        if (h->n == h->k && ez * ez > h->d2[h->n - 1]) break;
        d2 = ex * ex + ey * ey + ez * ez;
        if (h->n < h->k || d2 <= h->d2[h->n - 1]) psimp__cloud_knn_insert(h, d2, (psimp_index)(m - 1));
    }
}

/* Continues an exact k-nearest search of q (grid frame) in h with the rings of columns at
 * Chebyshev distance r0, r0 + 1, ... from q's column (rings below r0 are already in h). */
static size_t psimp__cloud_grid_rings(const psimp__cloud_grid *g, const double *q, psimp__cloud_knn *h, size_t r0)
{
    size_t col = psimp__cloud_grid_col(g, q[0], q[1]), cx = col % g->nx, cy = col / g->nx, r, i;
    double fx = q[0] - (g->x0 + (double)cx * g->cell), fy = q[1] - (g->y0 + (double)cy * g->cell), m;
    /* distance from q to its own column's border */
    m = fx; if (g->cell - fx < m) m = g->cell - fx;
    if (fy < m) m = fy;
    if (g->cell - fy < m) m = g->cell - fy;
    if (m < 0.0) m = 0.0;
    for (r = r0;; ++r) {
        double gr;
        if (r == 0) psimp__cloud_grid_scan(g, cx, cy, q, h);
        else {
            size_t x0 = cx >= r ? cx - r : 0, x1 = cx + r < g->nx ? cx + r : g->nx - 1;
            size_t y0 = cy >= r ? cy - r : 0, y1 = cy + r < g->ny ? cy + r : g->ny - 1;
            if (cy >= r) for (i = x0; i <= x1; ++i) psimp__cloud_grid_scan(g, i, cy - r, q, h);
            if (cy + r < g->ny) for (i = x0; i <= x1; ++i) psimp__cloud_grid_scan(g, i, cy + r, q, h);
            if (cx >= r) for (i = y0; i <= y1; ++i) if (i != cy - r && i != cy + r) psimp__cloud_grid_scan(g, cx - r, i, q, h);
            if (cx + r < g->nx) for (i = y0; i <= y1; ++i) if (i != cy - r && i != cy + r) psimp__cloud_grid_scan(g, cx + r, i, q, h);
        }
        if (cx < r + 1 && cy < r + 1 && cx + r + 1 >= g->nx && cy + r + 1 >= g->ny) break; /* whole grid seen */
        gr = (double)r * g->cell + m;
        if (h->n == h->k && h->d2[h->n - 1] < gr * gr) break;
    }
    return h->n;
}

/* Exact k nearest grid positions of q (grid frame), rings of columns outwards. */
static size_t psimp__cloud_grid_knn(const psimp__cloud_grid *g, const double *q, size_t k, psimp_index *pos, double *d2)
{
    psimp__cloud_knn h;
    h.k = k; h.n = 0; h.d2 = d2; h.pos = pos; h.order = g->order;
    return psimp__cloud_grid_rings(g, q, &h, 0);
}

/* The per-point fit: like psimp__cloud_acc_fit (no hint, no centroid) with the closed form. */
static double psimp__cloud_acc_fit_fast(const psimp__cloud_acc *a, double *nrm, double *w)
{
    double m[3], c[6], sum, cen[3];
    int i;
    if (a->n <= 0.0) return 1.0;
    for (i = 0; i < 3; ++i) m[i] = a->s[i] / a->n;
    c[0] = a->ss[0] / a->n - m[0] * m[0]; c[1] = a->ss[1] / a->n - m[0] * m[1];
    c[2] = a->ss[2] / a->n - m[0] * m[2]; c[3] = a->ss[3] / a->n - m[1] * m[1];
    c[4] = a->ss[4] / a->n - m[1] * m[2]; c[5] = a->ss[5] / a->n - m[2] * m[2];
    if (!psimp__cloud_eigen3_fast(c, w, nrm)) return psimp__cloud_acc_fit(a, NULL, nrm, cen, w);
    sum = w[0] + w[1] + w[2];
    if (!(sum > 0.0)) return 1.0;
    return w[0] > 0.0 ? w[0] / sum : 0.0;
}

/* ---- plane detection ---- */

typedef struct psimp__cloud_run {
    const psimp_pointcloud *cloud;
    psimp__cloud_grid grid;
    size_t n, k, min_size, min_adj;
    psimp_index *nbr;        /* n * k tree positions, PSIMP_NONE padded */
    float *normal;           /* 3 * n */
    float *score;            /* n */
    int32_t *lab;            /* n, tree order */
    psimp_index *queue;      /* n */
    psimp_index *front;      /* n: the growth's frontier (allocated by psimp__cloud_regions) */
    double *samples;         /* 3 * nsamples: k-th neighbour distance, PCA residual, |PCA nz| */
    size_t nsamples, stride;
    double spacing, noise, eps, cos_th, rk_median;
    double noise_v, eps_v, cos_th_v; /* the same for facades (near-vertical surfaces) */
    int use_file_normals, orient_up;
    const psimp_plane_options *opt;
    psimp_detected_plane *planes;
    size_t plane_count, plane_cap;
    void *ctx;
} psimp__cloud_run;

static int psimp__cloud_progress(const psimp_plane_options *o, const char *stage, double f)
{
    return o->progress && o->progress(o->progress_user, stage, f) != 0;
}

/* Brute force over grid positions [lo, hi). */
static void psimp__cloud_knn_range(const double *P, const double *q, size_t lo, size_t hi, psimp__cloud_knn *h)
{
    size_t m;
    for (m = lo; m < hi; ++m) {
        double ex = P[3 * m] - q[0], ey = P[3 * m + 1] - q[1], ez = P[3 * m + 2] - q[2], dd = ex * ex + ey * ey + ez * ez;
        if (h->n < h->k || dd <= h->d2[h->n - 1]) psimp__cloud_knn_insert(h, dd, (psimp_index)m);
    }
}

/* kNN of grid position i by brute force over the 3 x 3 columns around its own (three contiguous
 * position ranges rg[0..5]); while that is not proven exact, over the ring of 16 columns around
 * them (two ranges of 5 columns, 6 single columns: a quarter of the points needs it, and brute
 * force is 3x cheaper there than the z-sorted ring scan), then the rings beyond. */
static size_t psimp__cloud_knn_block(const psimp__cloud_grid *g, size_t i, const size_t *rg, size_t k,
                                     psimp_index *pos, double *d2)
{
    const double *q = g->points + 3 * i, *P = g->points;
    psimp__cloud_knn h;
    size_t r, col = psimp__cloud_grid_col(g, q[0], q[1]), cx = col % g->nx, cy = col / g->nx, nx = g->nx;
    double fx = q[0] - (g->x0 + (double)cx * g->cell), fy = q[1] - (g->y0 + (double)cy * g->cell), b;
    h.k = k; h.n = 0; h.d2 = d2; h.pos = pos; h.order = g->order;
    for (r = 0; r < 3; ++r) psimp__cloud_knn_range(P, q, rg[2 * r], rg[2 * r + 1], &h);
    b = fx; if (g->cell - fx < b) b = g->cell - fx;
    if (fy < b) b = fy;
    if (g->cell - fy < b) b = g->cell - fy;
    if (b < 0.0) b = 0.0;
    /* every point outside the block is at least b + cell away */
    if (h.n == h.k && h.d2[h.n - 1] < (b + g->cell) * (b + g->cell)) return h.n;
    {
        size_t c0 = cx >= 2 ? cx - 2 : 0, c1 = cx + 2 < nx ? cx + 2 : nx - 1, y0 = cy >= 1 ? cy - 1 : 0;
        size_t y1 = cy + 1 < g->ny ? cy + 1 : g->ny - 1, y;
        if (cy >= 2) psimp__cloud_knn_range(P, q, g->start[(cy - 2) * nx + c0], g->start[(cy - 2) * nx + c1 + 1], &h);
        if (cy + 2 < g->ny) psimp__cloud_knn_range(P, q, g->start[(cy + 2) * nx + c0], g->start[(cy + 2) * nx + c1 + 1], &h);
        for (y = y0; y <= y1; ++y) {
            if (cx >= 2) psimp__cloud_knn_range(P, q, g->start[y * nx + cx - 2], g->start[y * nx + cx - 1], &h);
            if (cx + 2 < nx) psimp__cloud_knn_range(P, q, g->start[y * nx + cx + 2], g->start[y * nx + cx + 3], &h);
        }
    }
    if (h.n == h.k && h.d2[h.n - 1] < (b + 2.0 * g->cell) * (b + 2.0 * g->cell)) return h.n;
    return psimp__cloud_grid_rings(g, q, &h, 3);
}

/* kNN graph, PCA normals, planarity; samples for the spacing and noise estimates. Column by
 * column: the 3 x 3 block around a column is three contiguous ranges of positions. */
static psimp_result psimp__cloud_neighbours(psimp__cloud_run *R)
{
    size_t i, j, k = R->k, n = R->n, ns = 0, col, cells;
    psimp_index pos[PSIMP__CLOUD_KMAX + 1];
    double d2[PSIMP__CLOUD_KMAX + 1];
    const psimp__cloud_grid *t = &R->grid;
    cells = t->nx * t->ny;
    for (col = 0; col < cells; ++col) {
        size_t lo = t->start[col], hi = t->start[col + 1], ix = col % t->nx, iy = col / t->nx, rg[6], total = 0, r;
        if (lo == hi) continue;
        for (r = 0; r < 3; ++r) { /* the own row first: near candidates tighten the bound early */
            size_t row = iy + (r == 0 ? 1 : r == 1 ? 0 : 2), c0 = ix > 0 ? ix - 1 : 0, c1 = ix + 1 < t->nx ? ix + 1 : t->nx - 1;
            rg[2 * r] = rg[2 * r + 1] = 0;
            if (row < 1 || row - 1 >= t->ny) continue;
            rg[2 * r] = t->start[(row - 1) * t->nx + c0];
            rg[2 * r + 1] = t->start[(row - 1) * t->nx + c1 + 1];
            total += rg[2 * r + 1] - rg[2 * r];
        }
        for (i = lo; i < hi; ++i) {
            const double *q = t->points + 3 * i;
            size_t got = 0, m = 0;
            psimp__cloud_acc acc;
            double nrm[3], w[3], sc, rk = 0.0, pca_nz;
            if ((i & 65535u) == 0 && psimp__cloud_progress(R->opt, "normals", (double)i / (double)n))
                return PSIMP_ERR_CANCELLED;
            if (total <= 160) got = psimp__cloud_knn_block(t, i, rg, k + 1, pos, d2);
            else got = psimp__cloud_grid_knn(t, q, k + 1, pos, d2);
            psimp__cloud_acc_init(&acc, q);
            psimp__cloud_acc_add(&acc, q);
            for (j = 0; j < got; ++j) {
                if (pos[j] == (psimp_index)i || m == k) continue;
                R->nbr[i * k + m++] = pos[j];
                psimp__cloud_acc_add(&acc, t->points + 3 * (size_t)pos[j]);
                rk = d2[j];
            }
            for (j = m; j < k; ++j) R->nbr[i * k + j] = PSIMP_NONE;
            sc = psimp__cloud_acc_fit_fast(&acc, nrm, w);
            pca_nz = fabs(nrm[2]);
            if (R->use_file_normals) {
                const double *fn = R->cloud->normals + 3 * (size_t)t->order[i];
                double len = sqrt(fn[0] * fn[0] + fn[1] * fn[1] + fn[2] * fn[2]);
                if (len > 0.0 && psimp__isfinite(len)) { nrm[0] = fn[0] / len; nrm[1] = fn[1] / len; nrm[2] = fn[2] / len; }
            }
            if (R->orient_up && nrm[2] < 0.0) { nrm[0] = -nrm[0]; nrm[1] = -nrm[1]; nrm[2] = -nrm[2]; }
            R->normal[3 * i] = (float)nrm[0]; R->normal[3 * i + 1] = (float)nrm[1]; R->normal[3 * i + 2] = (float)nrm[2];
            R->score[i] = (float)sc;
            if (i % R->stride == 0 && ns < R->nsamples && m == k) {
                R->samples[3 * ns] = sqrt(rk);
                R->samples[3 * ns + 1] = sqrt(w[0] > 0.0 ? w[0] : 0.0);
                R->samples[3 * ns + 2] = pca_nz;
                ns++;
            }
        }
    }
    R->nsamples = ns;
    return PSIMP_OK;
}


/* The value of rank `want` of a[0, n) (n > want), by quickselect (a is permuted): the medians
 * below need no full sort. */
static double psimp__cloud_nth(double *a, size_t n, size_t want)
{
    size_t lo = 0, hi = n;
    while (hi - lo > 1) {
        size_t m = lo + (hi - lo) / 2, lt = lo, i = lo, gt = hi;
        double piv, t, x = a[lo], y = a[m], z = a[hi - 1];
        piv = x < y ? (y < z ? y : x < z ? z : x) : (x < z ? x : y < z ? z : y); /* median of three */
        while (i < gt) { /* three-way: [lo, lt) < piv, [lt, gt) == piv, [gt, hi) > piv */
            if (a[i] < piv) { t = a[i]; a[i] = a[lt]; a[lt] = t; ++lt; ++i; }
            else if (a[i] > piv) { --gt; t = a[i]; a[i] = a[gt]; a[gt] = t; }
            else ++i;
        }
        if (want < lt) hi = lt;
        else if (want >= gt) lo = gt;
        else return piv;
    }
    return a[lo];
}

/* A sample is a facade sample when its PCA normal is within 30 degrees of horizontal. */
#define PSIMP__CLOUD_FACADE_NZ 0.5
#define PSIMP__CLOUD_COS45 0.70710678118654752
/* Median of the samples' column `col` over the samples of class `cls` (0 all, 1 not facade,
 * 2 facade); *count gets their number (the median is 0 when there are none). */
static psimp_result psimp__cloud_median(psimp__cloud_run *R, int col, int cls, double *out, size_t *count)
{
    size_t i, n = R->nsamples, m = 0;
    double *tmp;
    psimp_result r;
    *out = 0.0;
    *count = 0;
    if (n == 0) return PSIMP_OK;
    tmp = PSIMP__CAST(double *, psimp__alloc_array(R->ctx, n, sizeof(double)));
    if (!tmp) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < n; ++i) {
        int facade = R->samples[3 * i + 2] < PSIMP__CLOUD_FACADE_NZ;
        if (cls == 0 || (cls == 2) == facade) tmp[m++] = R->samples[3 * i + (size_t)col];
    }
    r = PSIMP_OK;
    if (m) *out = psimp__cloud_nth(tmp, m, m / 2);
    *count = m;
    psimp__free(R->ctx, tmp, n * sizeof(double));
    return r;
}

/* Normal threshold (cosine) from the noise and the k-th neighbour distance of a class:
 * 5 x the angular noise of a PCA normal over k points of radius rk, noise / (rk sqrt(k / 2)),
 * clamped to [15, 45] degrees; or the user's. */
static double psimp__cloud_cos_threshold(const psimp__cloud_run *R, double noise, double rk)
{
    double th, sig_th;
    if (R->opt->normal_threshold > 0.0) th = R->opt->normal_threshold;
    else {
        sig_th = rk > 0.0 ? atan(noise / (rk * sqrt(0.5 * (double)R->k))) : 0.0;
        th = 5.0 * sig_th * 180.0 / PSIMP__CLOUD_PI;
        if (th < 15.0) th = 15.0;
        if (th > 45.0) th = 45.0;
    }
    if (th > 89.0) th = 89.0;
    return cos(th * PSIMP__CLOUD_PI / 180.0);
}

/* Spacing, noise and thresholds: given, or derived from the samples. The noise is measured twice:
 * on facade samples (PCA normal within 30 degrees of horizontal) and on the others, because the
 * two differ in real data (photogrammetry sees facades at grazing angles; airborne LiDAR samples
 * them sparsely): one median over both lets the many roof and ground points set a threshold that
 * cuts a noisy facade into fragments. A class with fewer than 64 samples uses the other's. */
static psimp_result psimp__cloud_scales(psimp__cloud_run *R)
{
    const psimp_plane_options *o = R->opt;
    double rk, res, rk_v, res_v, unbias = sqrt((double)(R->k + 1) / (double)(R->k - 2));
    size_t n_all, n_top, n_v;
    psimp_result r = psimp__cloud_median(R, 0, 0, &rk, &n_all);
    if (r == PSIMP_OK) r = psimp__cloud_median(R, 1, 1, &res, &n_top);
    if (r == PSIMP_OK && n_top < 64) r = psimp__cloud_median(R, 1, 0, &res, &n_top);
    if (r == PSIMP_OK) r = psimp__cloud_median(R, 1, 2, &res_v, &n_v);
    if (r == PSIMP_OK && n_v >= 64) r = psimp__cloud_median(R, 0, 2, &rk_v, &n_v);
    if (r != PSIMP_OK) return r;
    R->rk_median = rk;
    R->spacing = o->spacing > 0.0 ? o->spacing : rk * sqrt(PSIMP__CLOUD_PI / (double)R->k);
    /* k + 1 points fitted by a plane (3 parameters): unbias the residual */
    R->noise = o->noise > 0.0 ? o->noise : res * unbias;
    R->noise_v = o->noise > 0.0 || n_v < 64 ? R->noise : res_v * unbias;
    if (n_v < 64) rk_v = rk;
    R->eps = o->distance_threshold > 0.0 ? o->distance_threshold : 3.0 * R->noise;
    if (o->distance_threshold <= 0.0 && R->eps < 0.1 * R->spacing) R->eps = 0.1 * R->spacing;
    if (!(R->eps > 0.0)) R->eps = 1e-9;
    /* a facade is never held tighter than a roof */
    R->eps_v = o->distance_threshold > 0.0 || !(3.0 * R->noise_v > R->eps) ? R->eps : 3.0 * R->noise_v;
    R->cos_th = psimp__cloud_cos_threshold(R, R->noise, rk);
    R->cos_th_v = psimp__cloud_cos_threshold(R, R->noise_v, rk_v);
    if (R->cos_th_v > R->cos_th) R->cos_th_v = R->cos_th;
    return PSIMP_OK;
}

typedef struct psimp__cloud_seed { float score; psimp_index pos; } psimp__cloud_seed;
static int psimp__cloud_cmp_seed(const void *a, const void *b, void *ctx)
{
    const psimp__cloud_seed *x = PSIMP__CAST(const psimp__cloud_seed *, a);
    const psimp__cloud_seed *y = PSIMP__CAST(const psimp__cloud_seed *, b);
    (void)ctx;
    if (x->score != y->score) return x->score < y->score ? -1 : 1;
    return x->pos < y->pos ? -1 : x->pos > y->pos ? 1 : 0;
}

/* Seeds by (score, position): an LSD radix sort on the float bits (scores are >= 0, so the bits
 * order like the values; stable, so ties keep position order) for large n, else the merge sort. */
static psimp_result psimp__cloud_sort_seeds(void *ctx, psimp__cloud_seed *seeds, size_t n)
{
    psimp__cloud_seed *tmp;
    size_t *cnt, i, pass;
    if (n < 65536) return psimp__sort(ctx, seeds, n, sizeof *seeds, psimp__cloud_cmp_seed, NULL);
    tmp = PSIMP__CAST(psimp__cloud_seed *, psimp__alloc_array(ctx, n, sizeof *tmp));
    cnt = PSIMP__CAST(size_t *, psimp__alloc_array(ctx, 65536, sizeof(size_t)));
    if (!tmp || !cnt) {
        psimp__free(ctx, tmp, tmp ? n * sizeof *tmp : 0);
        psimp__free(ctx, cnt, cnt ? 65536 * sizeof(size_t) : 0);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (pass = 0; pass < 2; ++pass) {
        psimp__cloud_seed *src = pass ? tmp : seeds, *dst = pass ? seeds : tmp;
        size_t sum = 0;
        memset(cnt, 0, 65536 * sizeof(size_t));
        for (i = 0; i < n; ++i) {
            uint32_t b;
            memcpy(&b, &src[i].score, sizeof b);
            cnt[(b >> (16 * pass)) & 0xFFFFu]++;
        }
        for (i = 0; i < 65536; ++i) { size_t c = cnt[i]; cnt[i] = sum; sum += c; }
        for (i = 0; i < n; ++i) {
            uint32_t b;
            memcpy(&b, &src[i].score, sizeof b);
            dst[cnt[(b >> (16 * pass)) & 0xFFFFu]++] = src[i];
        }
    }
    psimp__free(ctx, tmp, n * sizeof *tmp);
    psimp__free(ctx, cnt, 65536 * sizeof(size_t));
    return PSIMP_OK;
}

/* Grows one region from `seed` with label `label`; members end in queue[0, size). */
static size_t psimp__cloud_grow(psimp__cloud_run *R, size_t seed, int32_t label, double *nrm, double *cen)
{
    const double *P = R->grid.points;
    size_t k = R->k, head = 0, tail = 0, next_fit = 2 * (k + 1), pass, j, before, nf;
    psimp__cloud_acc acc;
    double hint[3], w[3], eps, eps0, cos_th;
    int facade;
    hint[0] = R->normal[3 * seed]; hint[1] = R->normal[3 * seed + 1]; hint[2] = R->normal[3 * seed + 2];
    /* a facade seed grows with the facade thresholds */
    facade = fabs(hint[2]) < PSIMP__CLOUD_FACADE_NZ;
    eps0 = facade ? R->eps_v : R->eps;
    cos_th = facade ? R->cos_th_v : R->cos_th;
    eps = eps0;
    /* initial plane: the seed's neighbourhood */
    psimp__cloud_acc_init(&acc, P + 3 * seed);
    psimp__cloud_acc_add(&acc, P + 3 * seed);
    for (j = 0; j < k && R->nbr[seed * k + j] != PSIMP_NONE; ++j)
        psimp__cloud_acc_add(&acc, P + 3 * (size_t)R->nbr[seed * k + j]);
    psimp__cloud_acc_fit(&acc, hint, nrm, cen, w);
    /* a seed whose own neighbourhood does not fit a plane within the threshold (vegetation,
     * clutter) starts nothing; its points may still join a region grown from elsewhere */
    if (!(sqrt(w[0] > 0.0 ? w[0] : 0.0) <= eps0)) return 0;
    if (R->use_file_normals) { nrm[0] = hint[0]; nrm[1] = hint[1]; nrm[2] = hint[2]; }
    psimp__cloud_acc_init(&acc, P + 3 * seed);
    R->lab[seed] = label;
    R->queue[tail++] = (psimp_index)seed;
    psimp__cloud_acc_add(&acc, P + 3 * seed);
    /* Pass 0 is a breadth-first growth; passes 1 and 2 (after a refit) rescan only the frontier:
     * the members that still had an unassigned neighbour when scanned (labels never return to
     * -1 during a growth, so the others cannot give anything), then the members they add. */
    for (pass = 0, nf = 0; pass < 3; ++pass) {
        size_t fr = 0, nf_next = 0;
        before = tail;
        head = pass == 0 ? 0 : before;
        while ((pass > 0 && fr < nf) || head < tail) {
            size_t i = pass > 0 && fr < nf ? R->front[fr++] : R->queue[head++];
            int open = 0;
            for (j = 0; j < k; ++j) {
                psimp_index q = R->nbr[i * k + j];
                const double *p;
                const float *qn;
                double dist, dot;
                if (q == PSIMP_NONE) break;
                if (R->lab[q] != -1) continue;
                open = 1;
                p = P + 3 * (size_t)q;
                dist = nrm[0] * (p[0] - cen[0]) + nrm[1] * (p[1] - cen[1]) + nrm[2] * (p[2] - cen[2]);
                if (fabs(dist) > eps) continue;
                qn = R->normal + 3 * (size_t)q;
                dot = nrm[0] * (double)qn[0] + nrm[1] * (double)qn[1] + nrm[2] * (double)qn[2];
                if (fabs(dot) < cos_th) continue;
                R->lab[q] = label;
                R->queue[tail++] = q;
                psimp__cloud_acc_add(&acc, p);
            }
            /* in place: nf_next never passes the read position fr while front is being read */
            if (open) R->front[nf_next++] = (psimp_index)i;
            if (tail >= next_fit) {
                psimp__cloud_acc_fit(&acc, nrm, nrm, cen, w);
                next_fit = 2 * tail;
                /* a surface noisier than the median (a rough facade) may use 3 x its own RMS,
                 * up to twice the threshold, once it is large enough for its RMS to mean it */
                if (tail >= 8 * (k + 1) && 3.0 * sqrt(w[0] > 0.0 ? w[0] : 0.0) > eps)
                    eps = 3.0 * sqrt(w[0]) < 2.0 * eps0 ? 3.0 * sqrt(w[0]) : 2.0 * eps0;
                /* an established facade: point normals only need to keep the growth off the
                 * ground and the other walls, near 90 degrees away (the distance test holds it
                 * to its slab), so the heavy tail of normals on rough facades passes */
                if (facade && tail >= 8 * (k + 1) && R->opt->normal_threshold <= 0.0 && cos_th > PSIMP__CLOUD_COS45)
                    cos_th = PSIMP__CLOUD_COS45;
            }
        }
        nf = nf_next;
        if (tail >= 3) psimp__cloud_acc_fit(&acc, nrm, nrm, cen, NULL);
        if (pass > 0 && tail == before) break;
    }
    return tail;
}

/* Fills D from a unit normal and a centroid (grid frame): world plane, orientation, kind. */
static void psimp__cloud_set_plane(const psimp__cloud_run *R, psimp_detected_plane *D, const double *nrm,
                                   const double *cen, size_t count, double rms)
{
    const psimp_plane_options *o = R->opt;
    double n0 = nrm[0], n1 = nrm[1], n2 = nrm[2], hz, vt;
    hz = o->horizontal_angle > 0.0 ? o->horizontal_angle : 5.0;
    vt = o->vertical_angle > 0.0 ? o->vertical_angle : 10.0;
    if (R->orient_up && n2 < 0.0) { n0 = -n0; n1 = -n1; n2 = -n2; }
    memset(D, 0, sizeof *D);
    D->centroid[0] = cen[0] + R->grid.centre[0];
    D->centroid[1] = cen[1] + R->grid.centre[1];
    D->centroid[2] = cen[2] + R->grid.centre[2];
    D->plane.nx = n0; D->plane.ny = n1; D->plane.nz = n2;
    D->plane.d = -(n0 * D->centroid[0] + n1 * D->centroid[1] + n2 * D->centroid[2]);
    D->inlier_count = count;
    D->rms = rms;
    if (fabs(n2) >= cos(hz * PSIMP__CLOUD_PI / 180.0)) D->kind = PSIMP_PLANE_HORIZONTAL;
    else if (fabs(n2) <= sin(vt * PSIMP__CLOUD_PI / 180.0)) D->kind = PSIMP_PLANE_VERTICAL;
    else D->kind = PSIMP_PLANE_SLOPED;
}

/* Records region `label` (members queue[0, size)) as a plane in world coordinates. */
static psimp_result psimp__cloud_commit(psimp__cloud_run *R, size_t size, const double *nrm, const double *cen)
{
    double s2 = 0.0;
    size_t i;
    psimp_result r = PSIMP__GROW(R->ctx, R->planes, R->plane_cap, R->plane_count + 1);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < size; ++i) {
        const double *p = R->grid.points + 3 * (size_t)R->queue[i];
        double d = nrm[0] * (p[0] - cen[0]) + nrm[1] * (p[1] - cen[1]) + nrm[2] * (p[2] - cen[2]);
        s2 += d * d;
    }
    psimp__cloud_set_plane(R, &R->planes[R->plane_count++], nrm, cen, size, sqrt(s2 / (double)size));
    return PSIMP_OK;
}

/* Seeds in order of planarity, then growth; regions below min_size give their points back. */
static psimp_result psimp__cloud_regions(psimp__cloud_run *R)
{
    size_t n = R->n, i;
    psimp__cloud_seed *seeds = PSIMP__CAST(psimp__cloud_seed *, psimp__alloc_array(R->ctx, n, sizeof(psimp__cloud_seed)));
    psimp_result r = PSIMP_OK;
    R->front = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, n, sizeof(psimp_index)));
    if (!seeds || !R->front) {
        psimp__free(R->ctx, seeds, seeds ? n * sizeof(psimp__cloud_seed) : 0);
        psimp__free(R->ctx, R->front, R->front ? n * sizeof(psimp_index) : 0);
        R->front = NULL;
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < n; ++i) {
        float sc = R->score[i];
        seeds[i].score = sc > 0.0f ? sc : 0.0f; /* also maps -0 to +0 for the radix sort */
        seeds[i].pos = (psimp_index)i;
        R->lab[i] = -1;
    }
    r = psimp__cloud_sort_seeds(R->ctx, seeds, n);
    for (i = 0; r == PSIMP_OK && i < n; ++i) {
        size_t s = seeds[i].pos, size, j;
        double nrm[3], cen[3];
        if ((i & 65535u) == 0 && psimp__cloud_progress(R->opt, "planes", (double)i / (double)n)) {
            r = PSIMP_ERR_CANCELLED;
            break;
        }
        if (R->lab[s] != -1) continue;
        if (R->plane_count >= (size_t)INT32_MAX) break;
        size = psimp__cloud_grow(R, s, (int32_t)R->plane_count, nrm, cen);
        if (size < R->min_size) {
            for (j = 0; j < size; ++j) R->lab[R->queue[j]] = -1;
            continue;
        }
        r = psimp__cloud_commit(R, size, nrm, cen);
    }
    psimp__free(R->ctx, seeds, n * sizeof(psimp__cloud_seed));
    psimp__free(R->ctx, R->front, n * sizeof(psimp_index));
    R->front = NULL;
    return r;
}

/* Completion: an unassigned point with a kNN neighbour in a region, within that region's distance
 * threshold of its plane, joins it (the nearest plane; ties to the lower label), in two sweeps
 * that each read only the labels of the sweep before (so the order of the points does not
 * matter). No normal test: these are the points whose PCA normal was spoilt by another surface
 * in their neighbourhood, such as a sparse facade's points next to the dense ground, which
 * otherwise stay holes along every facade foot and top. Counts and RMS are then recomputed. */
static psimp_result psimp__cloud_complete(psimp__cloud_run *R)
{
    size_t np = R->plane_count, n = R->n, k = R->k, i, j, sweep, m;
    const double *P = R->grid.points;
    double *pl;
    if (np == 0) return PSIMP_OK;
    pl = PSIMP__CAST(double *, psimp__alloc_array(R->ctx, np, 9 * sizeof(double)));
    if (!pl) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < np; ++i) { /* normal, centroid (grid frame), threshold, sum of squares, count */
        const psimp_detected_plane *D = &R->planes[i];
        double *q = pl + 9 * i, ec = fabs(D->plane.nz) < PSIMP__CLOUD_FACADE_NZ ? R->eps_v : R->eps, e = 3.0 * D->rms;
        q[0] = D->plane.nx; q[1] = D->plane.ny; q[2] = D->plane.nz;
        for (j = 0; j < 3; ++j) q[3 + j] = D->centroid[j] - R->grid.centre[j];
        q[6] = e < ec ? ec : e > 2.0 * ec ? 2.0 * ec : e;
        q[7] = 0.0; q[8] = 0.0;
    }
    for (sweep = 0; sweep < 2; ++sweep) {
        for (m = 0, i = 0; i < n; ++i) {
            int32_t best = -1;
            double bd = 0.0;
            if (R->lab[i] != -1) continue;
            for (j = 0; j < k; ++j) {
                psimp_index q = R->nbr[i * k + j];
                const double *c, *p = P + 3 * i;
                int32_t b;
                double d;
                if (q == PSIMP_NONE) break;
                b = R->lab[q];
                if (b < 0 || b == best) continue;
                c = pl + 9 * (size_t)b;
                d = fabs(c[0] * (p[0] - c[3]) + c[1] * (p[1] - c[4]) + c[2] * (p[2] - c[5]));
                if (d > c[6]) continue;
                if (best < 0 || d < bd || (d == bd && b < best)) { best = b; bd = d; }
            }
            if (best >= 0) { R->lab[i] = -2 - best; R->queue[m++] = (psimp_index)i; }
        }
        for (j = 0; j < m; ++j) R->lab[R->queue[j]] = -2 - R->lab[R->queue[j]];
        if (m == 0) break;
    }
    for (i = 0; i < n; ++i) {
        double *c;
        const double *p = P + 3 * i;
        double d;
        if (R->lab[i] < 0) continue;
        c = pl + 9 * (size_t)R->lab[i];
        d = c[0] * (p[0] - c[3]) + c[1] * (p[1] - c[4]) + c[2] * (p[2] - c[5]);
        c[7] += d * d;
        c[8] += 1.0;
    }
    for (i = 0; i < np; ++i) {
        R->planes[i].inlier_count = (size_t)pl[9 * i + 8];
        R->planes[i].rms = pl[9 * i + 8] > 0.0 ? sqrt(pl[9 * i + 7] / pl[9 * i + 8]) : 0.0;
    }
    psimp__free(R->ctx, pl, np * 9 * sizeof(double));
    return PSIMP_OK;
}


/* Contacts between regions, sorted (a pair appears once per point that links it): a point of a
 * region with a kNN neighbour in another, or an unassigned point with neighbours in both. */
static psimp_result psimp__cloud_contacts(psimp__cloud_run *R, uint64_t **out_keys, size_t *out_cap, size_t *out_n)
{
    uint64_t *keys = NULL, local[PSIMP__CLOUD_KMAX];
    size_t cap = 0, nk = 0, i, j, m, nl;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < R->n && r == PSIMP_OK; ++i) {
        int32_t a = R->lab[i], seen[PSIMP__CLOUD_KMAX + 1];
        size_t ns = 0, x, y;
        if (a >= 0) seen[ns++] = a;
        for (j = 0; j < R->k; ++j) {
            psimp_index q = R->nbr[i * R->k + j];
            int32_t b;
            if (q == PSIMP_NONE) break;
            b = R->lab[q];
            if (b < 0) continue;
            for (m = 0; m < ns && seen[m] != b; ++m) {}
            if (m == ns) seen[ns++] = b;
        }
        nl = 0;
        for (x = 0; x < ns; ++x)
            for (y = x + 1; y < ns; ++y) {
                int32_t p = seen[x], q = seen[y];
                if (a >= 0 && x != 0) continue; /* an assigned point links its own region only */
                if (nl < PSIMP__CLOUD_KMAX)
                    local[nl++] = p < q ? ((uint64_t)(uint32_t)p << 32) | (uint32_t)q : ((uint64_t)(uint32_t)q << 32) | (uint32_t)p;
            }
        if (!nl) continue;
        r = PSIMP__GROW(R->ctx, keys, cap, nk + nl);
        if (r == PSIMP_OK) for (m = 0; m < nl; ++m) keys[nk++] = local[m];
    }
    if (r == PSIMP_OK) r = psimp__sort_u64(R->ctx, keys, nk, sizeof(uint64_t));
    if (r != PSIMP_OK) { psimp__free(R->ctx, keys, cap * sizeof(uint64_t)); keys = NULL; cap = nk = 0; }
    *out_keys = keys; *out_cap = cap; *out_n = nk;
    return r;
}

/* Region pairs (i < j) with at least min_adjacency contacts. */
static psimp_result psimp__cloud_adjacency(psimp__cloud_run *R, psimp_planes *out)
{
    uint64_t *keys;
    size_t cap, nk, i, j, runs = 0;
    psimp_result r = psimp__cloud_contacts(R, &keys, &cap, &nk);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < nk; i = j) {
        for (j = i; j < nk && keys[j] == keys[i]; ++j) {}
        if (j - i >= R->min_adj) keys[runs++] = keys[i];
    }
    if (runs) {
        out->adjacency = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, runs, 2 * sizeof(psimp_index)));
        if (!out->adjacency) r = PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (r == PSIMP_OK) {
        for (i = 0; i < runs; ++i) {
            out->adjacency[2 * i] = (psimp_index)(keys[i] >> 32);
            out->adjacency[2 * i + 1] = (psimp_index)(keys[i] & 0xFFFFFFFFu);
        }
        out->adjacency_count = runs;
    }
    psimp__free(R->ctx, keys, cap * sizeof(uint64_t));
    return r;
}

/* ---- merging of coplanar neighbours ---- */

typedef struct psimp__cloud_pair { uint64_t key; size_t count; } psimp__cloud_pair;
static int psimp__cloud_cmp_pair(const void *a, const void *b, void *ctx)
{
    const psimp__cloud_pair *x = PSIMP__CAST(const psimp__cloud_pair *, a), *y = PSIMP__CAST(const psimp__cloud_pair *, b);
    (void)ctx;
    if (x->count != y->count) return x->count > y->count ? -1 : 1;
    return x->key < y->key ? -1 : x->key > y->key ? 1 : 0;
}
static psimp_index psimp__cloud_find(psimp_index *parent, psimp_index a)
{
    while (parent[a] != a) { parent[a] = parent[parent[a]]; a = parent[a]; }
    return a;
}
static void psimp__cloud_acc_merge(psimp__cloud_acc *d, const psimp__cloud_acc *s)
{
    int i;
    d->n += s->n;
    for (i = 0; i < 3; ++i) d->s[i] += s->s[i];
    for (i = 0; i < 6; ++i) d->ss[i] += s->ss[i];
}

/* Greedy merging over adjacent pairs, most contacts first: two regions merge when their
 * normals are within merge_angle and their union's RMS distance to its own plane is at most
 * max(eps / 2, 1.2 x the RMS of the noisier part), at most eps: a fragmented noisy facade becomes one plane,
 * a fold of a few degrees does not. Merged planes are refitted; the others are kept as they are. */
static psimp_result psimp__cloud_merge(psimp__cloud_run *R)
{
    size_t np = R->plane_count, nk = 0, cap = 0, i, j, npairs = 0, nnew = 0;
    uint64_t *keys = NULL;
    psimp__cloud_pair *pairs = NULL;
    psimp_index *parent = NULL, *newidx = NULL;
    psimp__cloud_acc *acc = NULL;
    unsigned char *merged = NULL;
    double zero[3] = {0.0, 0.0, 0.0}, ang = R->opt->merge_angle > 0.0 ? R->opt->merge_angle : 10.0, cm;
    psimp_result r;
    if (np < 2 || R->opt->no_merge) return PSIMP_OK;
    cm = cos(ang * PSIMP__CLOUD_PI / 180.0);
    r = psimp__cloud_contacts(R, &keys, &cap, &nk);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < nk; i = j, ++npairs) for (j = i; j < nk && keys[j] == keys[i]; ++j) {}
    pairs = PSIMP__CAST(psimp__cloud_pair *, psimp__alloc_array(R->ctx, npairs ? npairs : 1, sizeof *pairs));
    parent = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, np, sizeof *parent));
    newidx = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, np, sizeof *newidx));
    acc = PSIMP__CAST(psimp__cloud_acc *, psimp__alloc_array(R->ctx, np, sizeof *acc));
    merged = PSIMP__CAST(unsigned char *, psimp__calloc_array(R->ctx, np, 1));
    if (!pairs || !parent || !newidx || !acc || !merged) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (npairs = 0, i = 0; i < nk; i = j, ++npairs) {
        for (j = i; j < nk && keys[j] == keys[i]; ++j) {}
        pairs[npairs].key = keys[i];
        pairs[npairs].count = j - i;
    }
    r = psimp__sort(R->ctx, pairs, npairs, sizeof *pairs, psimp__cloud_cmp_pair, NULL);
    if (r != PSIMP_OK) goto done;
    for (i = 0; i < np; ++i) { parent[i] = (psimp_index)i; psimp__cloud_acc_init(&acc[i], zero); }
    for (i = 0; i < R->n; ++i) if (R->lab[i] >= 0) psimp__cloud_acc_add(&acc[R->lab[i]], R->grid.points + 3 * i);
    for (i = 0; i < npairs; ++i) {
        psimp_index a = psimp__cloud_find(parent, (psimp_index)(pairs[i].key >> 32));
        psimp_index b = psimp__cloud_find(parent, (psimp_index)(pairs[i].key & 0xFFFFFFFFu));
        psimp__cloud_acc u;
        double na[3], nb[3], nu[3], cen[3], w[3], ra, lim, epsc;
        if (pairs[i].count < R->min_adj || a == b) continue;
        psimp__cloud_acc_fit(&acc[a], NULL, na, cen, NULL);
        psimp__cloud_acc_fit(&acc[b], NULL, nb, cen, NULL);
        if (fabs(na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]) < cm) continue;
        epsc = fabs(na[2]) < PSIMP__CLOUD_FACADE_NZ || fabs(nb[2]) < PSIMP__CLOUD_FACADE_NZ ? R->eps_v : R->eps;
        psimp__cloud_acc_fit(&acc[a], NULL, na, cen, w);
        ra = w[0];
        psimp__cloud_acc_fit(&acc[b], NULL, nb, cen, w);
        if (w[0] > ra) ra = w[0];
        u = acc[a];
        psimp__cloud_acc_merge(&u, &acc[b]);
        psimp__cloud_acc_fit(&u, na, nu, cen, w);
        /* the union must fit as well as its noisier part (1.2 x its RMS), or within eps / 2 */
        lim = 0.5 * epsc;
        if (1.2 * sqrt(ra > 0.0 ? ra : 0.0) > lim) lim = 1.2 * sqrt(ra > 0.0 ? ra : 0.0);
        if (lim > epsc) lim = epsc; /* no drift through chains of merges */
        if (!(sqrt(w[0] > 0.0 ? w[0] : 0.0) <= lim)) continue;
        if (b < a) { psimp_index t = a; a = b; b = t; }
        parent[b] = a;
        acc[a] = u;
        merged[a] = 1;
    }
    for (i = 0; i < np; ++i) if (psimp__cloud_find(parent, (psimp_index)i) == (psimp_index)i) newidx[i] = (psimp_index)nnew++;
    for (i = 0; i < R->n; ++i) if (R->lab[i] >= 0) R->lab[i] = (int32_t)newidx[psimp__cloud_find(parent, (psimp_index)R->lab[i])];
    for (i = 0; i < np; ++i) {
        psimp_detected_plane *D;
        double n3[3], cen[3], w[3], hint[3];
        if (parent[i] != (psimp_index)i) continue;
        D = &R->planes[newidx[i]];
        if (newidx[i] != (psimp_index)i) *D = R->planes[i];
        if (!merged[i]) continue;
        hint[0] = D->plane.nx; hint[1] = D->plane.ny; hint[2] = D->plane.nz;
        psimp__cloud_acc_fit(&acc[i], hint, n3, cen, w);
        psimp__cloud_set_plane(R, D, n3, cen, (size_t)acc[i].n, sqrt(w[0] > 0.0 ? w[0] : 0.0));
    }
    R->plane_count = nnew;
done:
    psimp__free(R->ctx, keys, cap * sizeof(uint64_t));
    psimp__free(R->ctx, pairs, (npairs ? npairs : 1) * sizeof *pairs);
    psimp__free(R->ctx, parent, np * sizeof *parent);
    psimp__free(R->ctx, newidx, np * sizeof *newidx);
    psimp__free(R->ctx, acc, np * sizeof *acc);
    psimp__free(R->ctx, merged, np);
    return r;
}

PSIMP_API psimp_plane_options psimp_plane_options_default(void)
{
    psimp_plane_options o;
    memset(&o, 0, sizeof o);
    o.normals = PSIMP_NORMALS_AUTO;
    o.orientation = PSIMP_ORIENT_UP;
    return o;
}

PSIMP_API void psimp_planes_free(psimp_planes *p)
{
    if (!p) return;
    psimp__free(p->alloc_ctx, p->planes, p->plane_count * sizeof(psimp_detected_plane));
    psimp__free(p->alloc_ctx, p->labels, p->point_count * sizeof(int32_t));
    psimp__free(p->alloc_ctx, p->adjacency, p->adjacency_count * 2 * sizeof(psimp_index));
    p->planes = NULL; p->labels = NULL; p->adjacency = NULL;
    p->plane_count = p->point_count = p->adjacency_count = 0;
}

static void psimp__cloud_run_free(psimp__cloud_run *R)
{
    size_t n = R->n;
    psimp__free(R->ctx, R->nbr, n * R->k * sizeof(psimp_index));
    psimp__free(R->ctx, R->normal, n * 3 * sizeof(float));
    psimp__free(R->ctx, R->score, n * sizeof(float));
    psimp__free(R->ctx, R->lab, n * sizeof(int32_t));
    psimp__free(R->ctx, R->queue, n * sizeof(psimp_index));
    psimp__free(R->ctx, R->samples, R->nsamples * 3 * sizeof(double));
    psimp__free(R->ctx, R->planes, R->plane_cap * sizeof(psimp_detected_plane));
    psimp__cloud_grid_free(&R->grid);
}

/* Allocation of the work arrays and the output labels. */
static psimp_result psimp__cloud_alloc(psimp__cloud_run *R, psimp_planes *out)
{
    size_t n = R->n, nk;
    if (!psimp__size_mul(n, R->k, &nk) || !psimp__size_mul(nk, sizeof(psimp_index), &nk)) return PSIMP_ERR_TOO_LARGE;
    R->nbr = PSIMP__CAST(psimp_index *, psimp__alloc(R->ctx, nk));
    R->normal = PSIMP__CAST(float *, psimp__alloc_array(R->ctx, n, 3 * sizeof(float)));
    R->score = PSIMP__CAST(float *, psimp__alloc_array(R->ctx, n, sizeof(float)));
    R->lab = PSIMP__CAST(int32_t *, psimp__alloc_array(R->ctx, n, sizeof(int32_t)));
    R->queue = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, n, sizeof(psimp_index)));
    R->nsamples = n < 65536 ? n : 65536;
    R->stride = n / R->nsamples;
    R->samples = PSIMP__CAST(double *, psimp__alloc_array(R->ctx, R->nsamples, 3 * sizeof(double)));
    out->labels = PSIMP__CAST(int32_t *, psimp__alloc_array(R->ctx, n, sizeof(int32_t)));
    if (out->labels) out->point_count = n;
    if (!R->nbr || !R->normal || !R->score || !R->lab || !R->queue || !R->samples || !out->labels)
        return PSIMP_ERR_OUT_OF_MEMORY;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_pointcloud_estimate_normals(const psimp_pointcloud *cloud, int k, int orientation,
                                                         void *alloc_ctx, double *out_normals,
                                                         double *out_planarity)
{
    psimp_plane_options o = psimp_plane_options_default();
    psimp_planes dummy;
    psimp__cloud_run R;
    psimp_result r;
    size_t i, nsamples_alloc;
    if (!cloud || !out_normals || (cloud->count && !cloud->xyz) || k < 0) return PSIMP_ERR_INVALID_ARGUMENT;
    if (cloud->count == 0) return PSIMP_OK;
    if (cloud->count >= (size_t)PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
    o.alloc_ctx = alloc_ctx;
    memset(&R, 0, sizeof R);
    memset(&dummy, 0, sizeof dummy);
    R.cloud = cloud; R.opt = &o; R.ctx = alloc_ctx; R.n = cloud->count;
    R.k = k ? (size_t)k : 10;
    if (R.k < 3) R.k = 3;
    if (R.k > PSIMP__CLOUD_KMAX) R.k = PSIMP__CLOUD_KMAX;
    R.orient_up = orientation == PSIMP_ORIENT_UP;
    R.grid.ctx = alloc_ctx;
    r = psimp__cloud_grid_build(&R.grid, cloud->xyz, R.n, R.k + 1);
    if (r == PSIMP_OK) r = psimp__cloud_alloc(&R, &dummy);
    nsamples_alloc = R.nsamples;
    if (r == PSIMP_OK) r = psimp__cloud_neighbours(&R);
    if (r == PSIMP_OK)
        for (i = 0; i < R.n; ++i) {
            size_t j = R.grid.order[i];
            out_normals[3 * j] = (double)R.normal[3 * i];
            out_normals[3 * j + 1] = (double)R.normal[3 * i + 1];
            out_normals[3 * j + 2] = (double)R.normal[3 * i + 2];
            if (out_planarity) out_planarity[j] = (double)R.score[i];
        }
    R.nsamples = nsamples_alloc;
    psimp__cloud_run_free(&R);
    psimp_planes_free(&dummy);
    return r;
}

PSIMP_API psimp_result psimp_planes_detect(const psimp_pointcloud *cloud, const psimp_plane_options *opt,
                                           psimp_planes *out)
{
    psimp_plane_options defaults = psimp_plane_options_default();
    psimp__cloud_run R;
    psimp_result r = PSIMP_OK;
    size_t i, nsamples_alloc;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    if (!opt) opt = &defaults;
    out->alloc_ctx = opt->alloc_ctx;
    if (!cloud || (cloud->count && !cloud->xyz) || opt->distance_threshold < 0.0 || opt->noise < 0.0 ||
        opt->spacing < 0.0 || opt->normal_threshold < 0.0 || opt->k < 0)
        return PSIMP_ERR_INVALID_ARGUMENT;
    memset(&R, 0, sizeof R);
    R.cloud = cloud; R.opt = opt; R.ctx = opt->alloc_ctx; R.n = cloud->count;
    R.k = opt->k ? (size_t)opt->k : 10;
    if (R.k < 3) R.k = 3;
    if (R.k > PSIMP__CLOUD_KMAX) R.k = PSIMP__CLOUD_KMAX;
    /* below 2 (k + 1) points the growth never refitted the seed's plane */
    R.min_size = opt->min_region_size ? opt->min_region_size : (2 * (R.k + 1) > 10 ? 2 * (R.k + 1) : 10);
    if (R.min_size < 3) R.min_size = 3;
    R.min_adj = opt->min_adjacency ? opt->min_adjacency : 2;
    R.use_file_normals = opt->normals == PSIMP_NORMALS_AUTO && cloud->normals != NULL;
    R.orient_up = opt->orientation == PSIMP_ORIENT_UP;
    if (R.n == 0) return PSIMP_OK;
    if (R.n >= (size_t)PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
    R.grid.ctx = R.ctx;
    r = psimp__cloud_grid_build(&R.grid, cloud->xyz, R.n, R.k + 1);
    if (r == PSIMP_OK) r = psimp__cloud_alloc(&R, out);
    nsamples_alloc = R.nsamples;
    if (r == PSIMP_OK) r = psimp__cloud_neighbours(&R);
    if (r == PSIMP_OK) r = psimp__cloud_scales(&R);
    if (r == PSIMP_OK) r = psimp__cloud_regions(&R);
    if (r == PSIMP_OK) r = psimp__cloud_complete(&R);
    if (r == PSIMP_OK) r = psimp__cloud_merge(&R);
    if (r == PSIMP_OK) r = psimp__cloud_adjacency(&R, out);
    if (r == PSIMP_OK && psimp__cloud_progress(opt, "planes", 1.0)) r = PSIMP_ERR_CANCELLED;
    if (r == PSIMP_OK && R.plane_cap > R.plane_count) { /* exact size, so the free size is right */
        void *p = psimp__realloc(R.ctx, R.planes, R.plane_cap * sizeof(psimp_detected_plane),
                                 R.plane_count * sizeof(psimp_detected_plane));
        if (p) { R.planes = PSIMP__CAST(psimp_detected_plane *, p); R.plane_cap = R.plane_count; }
        else r = PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (r == PSIMP_OK) {
        for (i = 0; i < R.n; ++i) out->labels[R.grid.order[i]] = R.lab[i];
        out->planes = R.planes;
        out->plane_count = R.plane_count;
        R.planes = NULL; R.plane_cap = 0;
        out->spacing = R.spacing; out->noise = R.noise; out->distance_threshold = R.eps;
        out->facade_noise = R.noise_v; out->facade_distance_threshold = R.eps_v;
    }
    R.nsamples = nsamples_alloc;
    psimp__cloud_run_free(&R);
    if (r != PSIMP_OK) {
        psimp_planes_free(out);
        memset(out, 0, sizeof *out);
        out->alloc_ctx = opt->alloc_ctx;
    }
    return r;
}

/* =========================================================================
 * >>terrain   Ground filter (SMRF) and terrain model                     [impl]
 * =========================================================================
 * Both halves work on regular xy grids whose nodes sit at x0 + i cell, y0 + j cell, x0, y0 the
 * lower-left corner of the points' box; a point belongs to its nearest node. Holes are filled by
 * a coarse-to-fine membrane fill (psimp__terrain_fill): linear in the grid, no iteration count
 * that grows with the hole size (a canal or a big roof is hundreds of cells). Decisions where
 * SMRF's paper is silent or that differ from it: the openings use square windows (separable
 * van Herk / Gil-Werman min and max filters, O(grid) per window whatever its size); pits of one
 * or two cells in the minimum surface (low noise) are replaced by the next lowest point above
 * them before the openings, since one low point would otherwise drag a whole window down; empty
 * cells enter the openings filled with their lowest neighbour (objects beside empty water keep
 * their edges), and the provisional terrain with the smooth fill; the elevation threshold scales
 * with the cell. */

/* Grids beyond this many nodes are refused (each costs tens of bytes a node). */
#define PSIMP__TERRAIN_MAX_NODES ((size_t)1 << 27)

typedef struct psimp__tgrid {
    double x0, y0, cell;
    size_t nx, ny;
} psimp__tgrid;

/* The xy box of the points; PSIMP_ERR_NONFINITE for a NaN or infinite coordinate. */
static psimp_result psimp__terrain_box(const double *xyz, size_t n, double box[4])
{
    size_t i;
    box[0] = box[1] = box[2] = box[3] = 0.0;
    for (i = 0; i < n; ++i) {
        const double *p = xyz + 3 * i;
        if (!psimp__isfinite(p[0]) || !psimp__isfinite(p[1]) || !psimp__isfinite(p[2])) return PSIMP_ERR_NONFINITE;
        if (i == 0 || p[0] < box[0]) box[0] = p[0];
        if (i == 0 || p[1] < box[1]) box[1] = p[1];
        if (i == 0 || p[0] > box[2]) box[2] = p[0];
        if (i == 0 || p[1] > box[3]) box[3] = p[1];
    }
    return PSIMP_OK;
}

/* Nodes at the given spacing covering the box (every point's nearest node exists). */
static psimp_result psimp__terrain_grid(const double box[4], double cell, psimp__tgrid *g)
{
    double wx = (box[2] - box[0]) / cell, wy = (box[3] - box[1]) / cell;
    g->x0 = box[0]; g->y0 = box[1]; g->cell = cell;
    if (!(wx < 1e9) || !(wy < 1e9)) return PSIMP_ERR_TOO_LARGE;
    g->nx = (size_t)floor(wx + 0.5) + 1;
    g->ny = (size_t)floor(wy + 0.5) + 1;
    if (g->nx > PSIMP__TERRAIN_MAX_NODES / g->ny) return PSIMP_ERR_TOO_LARGE;
    return PSIMP_OK;
}

/* The grid at `cell`. A derived cell (limit != 0) is doubled until the grid has at most `limit`
 * nodes, so that scattered points (two clusters kilometres apart) cost memory in proportion to
 * their number, not to their box. */
static psimp_result psimp__terrain_grid_fit(const double box[4], double cell, size_t limit, psimp__tgrid *g)
{
    psimp_result r = psimp__terrain_grid(box, cell, g);
    int k;
    for (k = 0; limit && (r == PSIMP_ERR_TOO_LARGE || (r == PSIMP_OK && g->nx * g->ny > limit)) && k < 64; ++k)
        r = psimp__terrain_grid(box, cell *= 2.0, g);
    return r;
}
/* The node limit of derived grids: 4 nodes a point, and at least a 1024 x 1024 grid. */
static size_t psimp__terrain_limit(size_t count)
{
    return count < ((size_t)1 << 18) ? (size_t)1 << 20 : (count < PSIMP__TERRAIN_MAX_NODES / 4 ? 4 * count : PSIMP__TERRAIN_MAX_NODES);
}

static size_t psimp__terrain_node(const psimp__tgrid *g, double x, double y)
{
    double fx = floor((x - g->x0) / g->cell + 0.5), fy = floor((y - g->y0) / g->cell + 0.5);
    size_t i = fx <= 0.0 ? 0 : (size_t)fx, j = fy <= 0.0 ? 0 : (size_t)fy;
    if (i >= g->nx) i = g->nx - 1;
    if (j >= g->ny) j = g->ny - 1;
    return j * g->nx + i;
}

/* Bilinear value of a node grid at world (x, y), clamped to the grid's box. */
static double psimp__terrain_bilinear(const double *z, const psimp__tgrid *g, double x, double y)
{
    double fx = (x - g->x0) / g->cell, fy = (y - g->y0) / g->cell, tx, ty;
    size_t i, j, i1, j1;
    if (!(fx > 0.0)) fx = 0.0;
    if (!(fy > 0.0)) fy = 0.0;
    if (fx > (double)(g->nx - 1)) fx = (double)(g->nx - 1);
    if (fy > (double)(g->ny - 1)) fy = (double)(g->ny - 1);
    i = (size_t)fx; j = (size_t)fy;
    i1 = i + 1 < g->nx ? i + 1 : i; j1 = j + 1 < g->ny ? j + 1 : j;
    tx = fx - (double)i; ty = fy - (double)j;
    return (1.0 - ty) * ((1.0 - tx) * z[j * g->nx + i] + tx * z[j * g->nx + i1]) +
           ty * ((1.0 - tx) * z[j1 * g->nx + i] + tx * z[j1 * g->nx + i1]);
}

/* Point spacing of the flagged points (flags NULL = all): sqrt(occupied area / count), the area
 * counted in 4 m cells (coarse enough that sparse airborne data fills most of them). */
static psimp_result psimp__terrain_spacing(void *ctx, const double *xyz, size_t n, const uint8_t *flags,
                                           const double box[4], double *out)
{
    psimp__tgrid g;
    unsigned char *occ;
    size_t i, m = 0, cells = 0, nodes;
    psimp_result r = psimp__terrain_grid_fit(box, 4.0, psimp__terrain_limit(n), &g);
    *out = 1.0;
    if (r != PSIMP_OK) return r;
    nodes = g.nx * g.ny;
    occ = PSIMP__CAST(unsigned char *, psimp__calloc_array(ctx, nodes, 1));
    if (!occ) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < n; ++i) {
        size_t k;
        if (flags && !flags[i]) continue;
        k = psimp__terrain_node(&g, xyz[3 * i], xyz[3 * i + 1]);
        m++;
        if (!occ[k]) { occ[k] = 1; cells++; }
    }
    psimp__free(ctx, occ, nodes);
    if (m > 0) *out = sqrt((double)cells * 16.0 / (double)m);
    return PSIMP_OK;
}

/* One level of the fill: z[k] valid where known[k]; fills the others. Averages the known nodes
 * onto a grid of half the resolution (tent weights around the even nodes; a known even node
 * keeps its value), fills that level
 * recursively, takes its bilinear value at the unknown nodes, then relaxes them with Gauss-Seidel
 * sweeps of the Laplace equation (the known nodes stay fixed). */
static psimp_result psimp__terrain_fill_level(void *ctx, double *z, unsigned char *known, size_t nx, size_t ny)
{
    size_t cnx = (nx + 1) / 2, cny = (ny + 1) / 2, i, j, n = nx * ny, cn, unknown = 0, s;
    double *cz;
    unsigned char *ck;
    psimp_result r;
    for (i = 0; i < n; ++i) unknown += !known[i];
    if (unknown == 0) return PSIMP_OK;
    if (unknown == n || n == 1) return PSIMP_ERR_DEGENERATE; /* the caller guarantees a known node */
    cn = cnx * cny;
    cz = PSIMP__CAST(double *, psimp__alloc_array(ctx, cn, sizeof(double)));
    ck = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, cn, 1));
    if (!cz || !ck) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (j = 0; j < cny; ++j)
        for (i = 0; i < cnx; ++i) {
            double sw = 0.0, sz = 0.0;
            int di, dj;
            for (dj = -1; dj <= 1; ++dj)
                for (di = -1; di <= 1; ++di) {
                    long fi = (long)(2 * i) + di, fj = (long)(2 * j) + dj;
                    size_t k;
                    double w;
                    if (fi < 0 || fj < 0 || fi >= (long)nx || fj >= (long)ny) continue;
                    k = (size_t)fj * nx + (size_t)fi;
                    if (!known[k]) continue;
                    w = (double)((2 - (di < 0 ? -di : di)) * (2 - (dj < 0 ? -dj : dj)));
                    sw += w; sz += w * z[k];
                }
            ck[j * cnx + i] = sw > 0.0;
            cz[j * cnx + i] = sw > 0.0 ? sz / sw : 0.0;
            /* a known node under the coarse one is its exact value: the average is off-centre
               along the border of a hole, and that bias grows level by level */
            if (known[2 * j * nx + 2 * i]) cz[j * cnx + i] = z[2 * j * nx + 2 * i];
        }
    if (cn == n) { r = PSIMP_ERR_INTERNAL; goto done; }
    r = psimp__terrain_fill_level(ctx, cz, ck, cnx, cny);
    if (r != PSIMP_OK) goto done;
    for (j = 0; j < ny; ++j)
        for (i = 0; i < nx; ++i) {
            size_t i0 = i / 2, j0 = j / 2, i1 = (i & 1) && i0 + 1 < cnx ? i0 + 1 : i0;
            size_t j1 = (j & 1) && j0 + 1 < cny ? j0 + 1 : j0;
            if (known[j * nx + i]) continue;
            z[j * nx + i] = 0.25 * (cz[j0 * cnx + i0] + cz[j0 * cnx + i1] + cz[j1 * cnx + i0] + cz[j1 * cnx + i1]);
        }
    /* a few sweeps smooth the blocky upsampled values; the coarse level already carries the
       long-range shape, so their number need not grow with the hole */
    for (s = 0; s < 4; ++s)
        for (j = 0; j < ny; ++j)
            for (i = 0; i < nx; ++i) {
                size_t k = j * nx + i;
                double sum = 0.0;
                int c = 0;
                if (known[k]) continue;
                if (i > 0) { sum += z[k - 1]; c++; }
                if (i + 1 < nx) { sum += z[k + 1]; c++; }
                if (j > 0) { sum += z[k - nx]; c++; }
                if (j + 1 < ny) { sum += z[k + nx]; c++; }
                if (c) z[k] = sum / c;
            }
done:
    psimp__free(ctx, cz, cn * sizeof(double));
    psimp__free(ctx, ck, cn);
    return r;
}

/* Fills the nodes of z (nx * ny) where known is 0; known is left as it was.
 * PSIMP_ERR_DEGENERATE when no node is known. */
static psimp_result psimp__terrain_fill(void *ctx, double *z, const unsigned char *known, size_t nx, size_t ny)
{
    size_t n = nx * ny;
    unsigned char *k = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, n, 1));
    psimp_result r;
    if (!k) return PSIMP_ERR_OUT_OF_MEMORY;
    memcpy(k, known, n);
    r = psimp__terrain_fill_level(ctx, z, k, nx, ny);
    psimp__free(ctx, k, n);
    return r;
}

/* Marks the nodes within `radius` nodes (Euclidean, in node units) of a marked node: per row the
 * distance to the nearest mark, then the disk test over the rows within reach. */
static psimp_result psimp__terrain_dilate(void *ctx, unsigned char *mark, size_t nx, size_t ny, size_t radius)
{
    size_t n = nx * ny, i, j, far = nx + radius + 1;
    size_t *d = PSIMP__CAST(size_t *, psimp__alloc_array(ctx, n, sizeof(size_t)));
    if (!d) return PSIMP_ERR_OUT_OF_MEMORY;
    for (j = 0; j < ny; ++j) {
        size_t *row = d + j * nx, last = far;
        for (i = 0; i < nx; ++i) {
            if (mark[j * nx + i]) last = 0; else if (last < far) last++;
            row[i] = last;
        }
        last = far;
        for (i = nx; i-- > 0;) {
            if (mark[j * nx + i]) last = 0; else if (last < far) last++;
            if (last < row[i]) row[i] = last;
        }
    }
    for (j = 0; j < ny; ++j)
        for (i = 0; i < nx; ++i) {
            size_t j0 = j >= radius ? j - radius : 0, j1 = j + radius < ny ? j + radius : ny - 1, jj;
            if (mark[j * nx + i]) continue;
            for (jj = j0; jj <= j1; ++jj) {
                size_t dy = jj > j ? jj - j : j - jj, dx = d[jj * nx + i];
                if (dx <= radius && dx * dx + dy * dy <= radius * radius) { mark[j * nx + i] = 2; break; }
            }
        }
    for (i = 0; i < n; ++i) mark[i] = mark[i] != 0;
    psimp__free(ctx, d, n * sizeof(size_t));
    return PSIMP_OK;
}

/* Deterministic selection of the k-th smallest value of a[0..n) (a is reordered). */
static double psimp__terrain_select(double *a, size_t n, size_t k)
{
    size_t lo = 0, hi = n - 1;
    while (lo < hi) {
        double x = a[lo + (hi - lo) / 2], t;
        size_t i = lo, j = hi;
        while (i <= j) {
            while (a[i] < x) i++;
            while (a[j] > x) j--;
            if (i <= j) { t = a[i]; a[i] = a[j]; a[j] = t; i++; if (j == 0) break; j--; }
        }
        if (k <= j) hi = j;
        else if (k >= i) lo = i;
        else break;
    }
    return a[k];
}

PSIMP_API void psimp_terrain_free(psimp_terrain *t)
{
    size_t n;
    if (!t) return;
    n = t->nx * t->ny;
    psimp__free(t->alloc_ctx, t->z, n * sizeof(double));
    psimp__free(t->alloc_ctx, t->support, n);
    psimp__free(t->alloc_ctx, t->covered, n);
    t->z = NULL; t->support = NULL; t->covered = NULL;
    t->nx = t->ny = 0;
}

/* The node heights: per node the median of its ground points (bucketed by a counting sort). */
static psimp_result psimp__terrain_heights(void *ctx, const double *xyz, size_t count, const uint8_t *is_ground,
                                           const psimp__tgrid *g, psimp_terrain *t)
{
    size_t n = g->nx * g->ny, i, m = 0;
    size_t *start = PSIMP__CAST(size_t *, psimp__calloc_array(ctx, n + 1, sizeof(size_t)));
    double *zs = NULL;
    for (i = 0; start && i < count; ++i)
        if (!is_ground || is_ground[i]) { start[psimp__terrain_node(g, xyz[3 * i], xyz[3 * i + 1]) + 1]++; m++; }
    zs = PSIMP__CAST(double *, psimp__alloc_array(ctx, m, sizeof(double)));
    if (!start || !zs) {
        psimp__free(ctx, start, (n + 1) * sizeof(size_t));
        psimp__free(ctx, zs, m * sizeof(double));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < n; ++i) start[i + 1] += start[i];
    for (i = 0; i < count; ++i)
        if (!is_ground || is_ground[i]) zs[start[psimp__terrain_node(g, xyz[3 * i], xyz[3 * i + 1])]++] = xyz[3 * i + 2];
    for (i = n; i > 0; --i) start[i] = start[i - 1];
    start[0] = 0;
    for (i = 0; i < n; ++i) {
        size_t c = start[i + 1] - start[i];
        t->support[i] = c > 0;
        t->z[i] = 0.0;
        if (c > 0) {
            double *v = zs + start[i], lo = psimp__terrain_select(v, c, (c - 1) / 2), hi = HUGE_VAL;
            size_t q;
            if (c % 2) { t->z[i] = lo; continue; }
            for (q = c / 2; q < c; ++q) if (v[q] < hi) hi = v[q]; /* the selection left the upper half above */
            t->z[i] = 0.5 * (lo + hi);
        }
    }
    psimp__free(ctx, start, (n + 1) * sizeof(size_t));
    psimp__free(ctx, zs, m * sizeof(double));
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_terrain_build(const double *xyz, size_t count, const uint8_t *is_ground, double cell,
                                           void *alloc_ctx, psimp_terrain *out)
{
    double box[4];
    psimp__tgrid g;
    psimp_result r;
    size_t i, n, ground = 0, radius;
    double ss = 0.0;
    int derived;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    out->alloc_ctx = alloc_ctx;
    if (!xyz || count == 0 || !(cell >= 0.0) || !psimp__isfinite(cell)) return PSIMP_ERR_INVALID_ARGUMENT;
    if ((r = psimp__terrain_box(xyz, count, box)) != PSIMP_OK) return r;
    for (i = 0; i < count; ++i) ground += !is_ground || is_ground[i];
    if (ground == 0) return PSIMP_ERR_DEGENERATE;
    derived = cell == 0.0;
    if (derived) {
        double sp;
        if ((r = psimp__terrain_spacing(alloc_ctx, xyz, count, is_ground, box, &sp)) != PSIMP_OK) return r;
        /* two spacings put a few ground points in most cells, so the median means something */
        cell = 2.0 * sp > 1.0 ? 2.0 * sp : 1.0;
    }
    if ((r = psimp__terrain_grid_fit(box, cell, derived ? psimp__terrain_limit(count) : 0, &g)) != PSIMP_OK) return r;
    n = g.nx * g.ny;
    out->x0 = g.x0; out->y0 = g.y0; out->cell = g.cell; out->nx = g.nx; out->ny = g.ny;
    out->z = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, n, sizeof(double)));
    out->support = PSIMP__CAST(unsigned char *, psimp__alloc_array(alloc_ctx, n, 1));
    out->covered = PSIMP__CAST(unsigned char *, psimp__calloc_array(alloc_ctx, n, 1));
    if (!out->z || !out->support || !out->covered) { r = PSIMP_ERR_OUT_OF_MEMORY; goto fail; }
    if ((r = psimp__terrain_heights(alloc_ctx, xyz, count, is_ground, &g, out)) != PSIMP_OK) goto fail;
    if ((r = psimp__terrain_fill(alloc_ctx, out->z, out->support, g.nx, g.ny)) != PSIMP_OK) goto fail;
    for (i = 0; i < count; ++i) out->covered[psimp__terrain_node(&g, xyz[3 * i], xyz[3 * i + 1])] = 1;
    /* "about 2 m": the data area reaches a little past the last points, not across a street */
    radius = (size_t)floor(2.0 / cell + 0.5);
    if (radius > 0 && (r = psimp__terrain_dilate(alloc_ctx, out->covered, g.nx, g.ny, radius)) != PSIMP_OK) goto fail;
    for (i = 0; i < count; ++i)
        if (!is_ground || is_ground[i]) {
            double e = xyz[3 * i + 2] - psimp__terrain_bilinear(out->z, &g, xyz[3 * i], xyz[3 * i + 1]);
            ss += e * e;
        }
    out->rms = sqrt(ss / (double)ground);
    return PSIMP_OK;
fail:
    psimp_terrain_free(out);
    memset(out, 0, sizeof *out);
    out->alloc_ctx = alloc_ctx;
    return r;
}

PSIMP_API double psimp_terrain_height(const psimp_terrain *t, double x, double y)
{
    psimp__tgrid g;
    if (!t || !t->z || t->nx == 0 || t->ny == 0) return 0.0;
    g.x0 = t->x0; g.y0 = t->y0; g.cell = t->cell; g.nx = t->nx; g.ny = t->ny;
    return psimp__terrain_bilinear(t->z, &g, x, y);
}

PSIMP_API int psimp_terrain_covered(const psimp_terrain *t, double x, double y)
{
    psimp__tgrid g;
    if (!t || !t->covered || t->nx == 0 || t->ny == 0 || !psimp__isfinite(x) || !psimp__isfinite(y)) return 0;
    g.x0 = t->x0; g.y0 = t->y0; g.cell = t->cell; g.nx = t->nx; g.ny = t->ny;
    return t->covered[psimp__terrain_node(&g, x, y)] != 0;
}

PSIMP_API psimp_result psimp_terrain_mesh(const psimp_terrain *t, psimp_terrain_keep_fn keep, void *user,
                                          void *alloc_ctx, psimp_mesh *out)
{
    size_t nx, ny, i, j, squares = 0, verts = 0, f = 0, sq_n;
    unsigned char *sq = NULL;
    psimp_index *vmap = NULL;
    psimp_result r = PSIMP_OK;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    out->alloc_ctx = alloc_ctx;
    if (!t || !t->z || !t->covered || t->nx == 0 || t->ny == 0) return PSIMP_ERR_INVALID_ARGUMENT;
    nx = t->nx; ny = t->ny;
    sq_n = (nx - 1) * (ny - 1);
    sq = PSIMP__CAST(unsigned char *, psimp__calloc_array(alloc_ctx, sq_n, 1));
    vmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(alloc_ctx, nx * ny, sizeof(psimp_index)));
    if ((sq_n && !sq) || !vmap) { r = PSIMP_ERR_OUT_OF_MEMORY; goto fail; }
    for (i = 0; i < nx * ny; ++i) vmap[i] = PSIMP_NONE;
    for (j = 0; j + 1 < ny; ++j)
        for (i = 0; i + 1 < nx; ++i) {
            size_t k = j * nx + i;
            int on = keep ? keep(user, t, i, j) != 0
                          : (t->covered[k] && t->covered[k + 1] && t->covered[k + nx] && t->covered[k + nx + 1]);
            if (!on) continue;
            sq[j * (nx - 1) + i] = 1;
            squares++;
            vmap[k] = vmap[k + 1] = vmap[k + nx] = vmap[k + nx + 1] = 0;
        }
    for (i = 0; i < nx * ny; ++i) verts += vmap[i] == 0;
    if (verts >= (size_t)PSIMP_NONE || squares >= (size_t)PSIMP_NONE / 6) { r = PSIMP_ERR_TOO_LARGE; goto fail; }
    out->positions = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, verts, 3 * sizeof(double)));
    out->face_offsets = PSIMP__CAST(psimp_index *, psimp__alloc_array(alloc_ctx, 2 * squares + 1, sizeof(psimp_index)));
    out->face_indices = PSIMP__CAST(psimp_index *, psimp__alloc_array(alloc_ctx, 6 * squares, sizeof(psimp_index)));
    out->face_group = PSIMP__CAST(psimp_index *, psimp__calloc_array(alloc_ctx, 2 * squares, sizeof(psimp_index)));
    out->groups = PSIMP__CAST(psimp_mesh_group *, psimp__calloc_array(alloc_ctx, 1, sizeof(psimp_mesh_group)));
    if ((verts && !out->positions) || !out->face_offsets || (squares && (!out->face_indices || !out->face_group)) ||
        !out->groups) { r = PSIMP_ERR_OUT_OF_MEMORY; goto fail; }
    out->vertex_count = verts; out->face_count = 2 * squares; out->group_count = 1;
    memcpy(out->groups[0].name, "ground", 7);
    out->groups[0].kind = PSIMP_SURFACE_GROUND;
    out->groups[0].building = PSIMP_NONE;
    verts = 0;
    for (j = 0; j < ny; ++j)
        for (i = 0; i < nx; ++i) {
            size_t k = j * nx + i;
            if (vmap[k] == PSIMP_NONE) continue;
            vmap[k] = (psimp_index)verts;
            out->positions[3 * verts] = t->x0 + (double)i * t->cell;
            out->positions[3 * verts + 1] = t->y0 + (double)j * t->cell;
            out->positions[3 * verts + 2] = t->z[k];
            verts++;
        }
    out->face_offsets[0] = 0;
    for (j = 0; j + 1 < ny; ++j)
        for (i = 0; i + 1 < nx; ++i) {
            size_t k = j * nx + i;
            psimp_index *fi;
            if (!sq[j * (nx - 1) + i]) continue;
            fi = out->face_indices + 3 * f;
            /* (i, j) -> (i + 1, j) -> (i + 1, j + 1) turns left seen from above (x east, y north) */
            fi[0] = vmap[k]; fi[1] = vmap[k + 1]; fi[2] = vmap[k + nx + 1];
            fi[3] = vmap[k]; fi[4] = vmap[k + nx + 1]; fi[5] = vmap[k + nx];
            out->face_offsets[f + 1] = (psimp_index)(3 * f + 3);
            out->face_offsets[f + 2] = (psimp_index)(3 * f + 6);
            f += 2;
        }
    psimp__free(alloc_ctx, sq, sq_n);
    psimp__free(alloc_ctx, vmap, nx * ny * sizeof(psimp_index));
    return PSIMP_OK;
fail:
    psimp__free(alloc_ctx, sq, sq_n);
    psimp__free(alloc_ctx, vmap, nx * ny * sizeof(psimp_index));
    psimp__free(alloc_ctx, out->positions, verts * 3 * sizeof(double));
    psimp__free(alloc_ctx, out->face_offsets, (2 * squares + 1) * sizeof(psimp_index));
    psimp__free(alloc_ctx, out->face_indices, 6 * squares * sizeof(psimp_index));
    psimp__free(alloc_ctx, out->face_group, 2 * squares * sizeof(psimp_index));
    psimp__free(alloc_ctx, out->groups, sizeof(psimp_mesh_group));
    memset(out, 0, sizeof *out);
    out->alloc_ctx = alloc_ctx;
    return r;
}

/* ---- ground filter (SMRF) ---- */

PSIMP_API psimp_ground_options psimp_ground_options_default(void)
{
    psimp_ground_options o;
    memset(&o, 0, sizeof o);
    return o;
}

static int psimp__ground_progress(const psimp_ground_options *o, double f)
{
    return o->progress && o->progress(o->progress_user, "ground", f) != 0;
}

/* Sliding minimum (mx = 0) or maximum (mx = 1) of a[0..n) over the windows [i - r, i + r]
 * clipped to the line (van Herk / Gil-Werman: prefix and suffix runs in blocks of 2r + 1).
 * out may be a; g and h are n-element scratch. */
static void psimp__ground_slide(const double *a, size_t n, size_t r, int mx, double *g, double *h, double *out)
{
    size_t w = 2 * r + 1, i, b, e, last;
    if (r == 0 || n < 2) { if (out != a) memcpy(out, a, n * sizeof(double)); return; }
#define PSIMP__GROUND_OP(u, v) (mx ? ((u) > (v) ? (u) : (v)) : ((u) < (v) ? (u) : (v)))
    for (b = 0; b < n; b += w) {
        e = b + w < n ? b + w : n;
        g[b] = a[b];
        for (i = b + 1; i < e; ++i) g[i] = PSIMP__GROUND_OP(g[i - 1], a[i]);
        h[e - 1] = a[e - 1];
        for (i = e - 1; i-- > b;) h[i] = PSIMP__GROUND_OP(h[i + 1], a[i]);
    }
    last = (n - 1) / w * w; /* start of the last block */
    /* a full window [i - r, i + r] spans at most two blocks; clipped ones lie within the first
       block, or end in the last */
    for (i = 0; i < n; ++i) {
        if (i < r) out[i] = g[i + r < n ? i + r : n - 1];
        else if (i + r >= n) out[i] = i - r >= last ? h[i - r] : PSIMP__GROUND_OP(h[i - r], g[n - 1]);
        else out[i] = PSIMP__GROUND_OP(h[i - r], g[i + r]);
    }
#undef PSIMP__GROUND_OP
}

/* Square-window erosion (mx = 0) or dilation (mx = 1) of the grid z, half-width r cells, in
 * place: rows then columns. line, g, h: max(nx, ny) doubles each. */
static void psimp__ground_morph(double *z, size_t nx, size_t ny, size_t r, int mx, double *line, double *g, double *h)
{
    size_t i, j;
    for (j = 0; j < ny; ++j) psimp__ground_slide(z + j * nx, nx, r, mx, g, h, z + j * nx);
    for (i = 0; i < nx; ++i) {
        for (j = 0; j < ny; ++j) line[j] = z[j * nx + i];
        psimp__ground_slide(line, ny, r, mx, g, h, line);
        for (j = 0; j < ny; ++j) z[j * nx + i] = line[j];
    }
}

typedef struct psimp__ground_run {
    const psimp_pointcloud *cloud;
    const psimp_ground_options *opt;
    void *ctx;
    psimp__tgrid g;
    size_t nodes;
    double cell, window, slope, et, es;
    double *zmin, *a, *b, *c, *line, *gs, *hs;  /* grids (nodes) and line scratch (max(nx, ny)) */
    unsigned char *known, *obj;
} psimp__ground_run;

/* Lowest point per cell; a cell far below all but one of its 8 neighbours (a pit: low noise,
 * alone or in pairs) takes the lowest of its points that are not that far below them instead, or
 * none. Two rounds, so that the middle of a run of three pits is seen once its ends are gone. */
static psimp_result psimp__ground_minimum(psimp__ground_run *R)
{
    const double *xyz = R->cloud->xyz;
    size_t n = R->cloud->count, i, k, pits = 0, nx = R->g.nx, ny = R->g.ny;
    /* low noise lies metres under the ground; a one-cell hole that deep in real ground is rare,
       and its points still get tested against the terrain at the end */
    const double pit_depth = 1.0;
    int round;
    psimp_result r;
    for (k = 0; k < R->nodes; ++k) R->zmin[k] = HUGE_VAL;
    for (i = 0; i < n; ++i) {
        k = psimp__terrain_node(&R->g, xyz[3 * i], xyz[3 * i + 1]);
        if (xyz[3 * i + 2] < R->zmin[k]) R->zmin[k] = xyz[3 * i + 2];
    }
    for (k = 0; k < R->nodes; ++k) R->known[k] = R->zmin[k] < HUGE_VAL;
    for (round = 0; round < 2; ++round) {
        memcpy(R->a, R->zmin, R->nodes * sizeof(double));
        if ((r = psimp__terrain_fill(R->ctx, R->a, R->known, nx, ny)) != PSIMP_OK) return r;
        for (k = 0, pits = 0; k < R->nodes; ++k) {
            size_t ci = k % nx, cj = k / nx, i0 = ci ? ci - 1 : 0, j0 = cj ? cj - 1 : 0, ii, jj;
            double low = HUGE_VAL, low2 = HUGE_VAL;
            R->b[k] = -HUGE_VAL; /* the floor of a cell's points; -inf = no pit */
            if (!R->known[k]) continue;
            for (jj = j0; jj <= cj + 1 && jj < ny; ++jj)
                for (ii = i0; ii <= ci + 1 && ii < nx; ++ii) {
                    double v = R->a[jj * nx + ii];
                    if (ii == ci && jj == cj) continue;
                    if (v < low) { low2 = low; low = v; } else if (v < low2) low2 = v;
                }
            /* a concave bank or a ditch has two neighbours about as low as itself */
            if (low2 < HUGE_VAL && low2 - R->zmin[k] > pit_depth) { R->b[k] = low2 - pit_depth; R->zmin[k] = HUGE_VAL; pits++; }
        }
        if (pits == 0) break;
        for (i = 0; i < n; ++i) {
            double z = xyz[3 * i + 2];
            k = psimp__terrain_node(&R->g, xyz[3 * i], xyz[3 * i + 1]);
            if (R->b[k] > -HUGE_VAL && z >= R->b[k] && z < R->zmin[k]) R->zmin[k] = z;
        }
        for (k = 0; k < R->nodes; ++k) R->known[k] = R->zmin[k] < HUGE_VAL;
    }
    return PSIMP_OK;
}

/* Fills the cells of z where known is 0 with the lowest known neighbour, layer by layer from the
 * known cells (breadth first, 8-neighbours): an empty area (water, a shadow behind a building)
 * takes the height of its lower surroundings, where a smooth fill would carry the heights of the
 * objects beside it (roofs, decks) into it and hide their edges from the openings.
 * PSIMP_ERR_DEGENERATE when nothing is known. */
static psimp_result psimp__ground_fill_low(void *ctx, double *z, const unsigned char *known, size_t nx, size_t ny)
{
    size_t n = nx * ny, head = 0, tail = 0, layer_end, k, q;
    unsigned char *st = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, n, 1));
    uint32_t *queue = PSIMP__CAST(uint32_t *, psimp__alloc_array(ctx, n, sizeof(uint32_t)));
    int d;
    static const int dx[8] = {-1, 0, 1, -1, 1, -1, 0, 1}, dy[8] = {-1, -1, -1, 0, 0, 1, 1, 1};
    if (!st || !queue) {
        psimp__free(ctx, st, n);
        psimp__free(ctx, queue, n * sizeof(uint32_t));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (k = 0; k < n; ++k) st[k] = known[k] ? 1 : 0; /* 1 = has a height, 2 = queued */
    for (k = 0; k < n; ++k) {
        size_t i = k % nx, j = k / nx;
        if (st[k]) continue;
        for (d = 0; d < 8; ++d) {
            long ii = (long)i + dx[d], jj = (long)j + dy[d];
            if (ii < 0 || jj < 0 || ii >= (long)nx || jj >= (long)ny) continue;
            if (st[(size_t)jj * nx + (size_t)ii] == 1) { st[k] = 2; queue[tail++] = (uint32_t)k; break; }
        }
    }
    if (tail == 0 && !known[0]) {
        for (k = 0; k < n && !known[k]; ++k) {}
        if (k == n) { psimp__free(ctx, st, n); psimp__free(ctx, queue, n * sizeof(uint32_t)); return PSIMP_ERR_DEGENERATE; }
    }
    while (head < tail) {
        layer_end = tail;
        for (q = head; q < layer_end; ++q) { /* heights from the layers before */
            size_t c = queue[q], i = c % nx, j = c / nx;
            double m = HUGE_VAL;
            for (d = 0; d < 8; ++d) {
                long ii = (long)i + dx[d], jj = (long)j + dy[d];
                size_t nb;
                if (ii < 0 || jj < 0 || ii >= (long)nx || jj >= (long)ny) continue;
                nb = (size_t)jj * nx + (size_t)ii;
                if (st[nb] == 1 && z[nb] < m) m = z[nb];
            }
            z[c] = m;
        }
        for (q = head; q < layer_end; ++q) st[queue[q]] = 1;
        for (q = head; q < layer_end; ++q) { /* the next layer */
            size_t c = queue[q], i = c % nx, j = c / nx;
            for (d = 0; d < 8; ++d) {
                long ii = (long)i + dx[d], jj = (long)j + dy[d];
                size_t nb;
                if (ii < 0 || jj < 0 || ii >= (long)nx || jj >= (long)ny) continue;
                nb = (size_t)jj * nx + (size_t)ii;
                if (st[nb] == 0) { st[nb] = 2; queue[tail++] = (uint32_t)nb; }
            }
        }
        head = layer_end;
    }
    psimp__free(ctx, st, n);
    psimp__free(ctx, queue, n * sizeof(uint32_t));
    return PSIMP_OK;
}

/* SMRF's progressive opening: windows of half-width 1 .. max_window / cell cells; a cell whose
 * opened height drops by more than slope x window from the previous window's is an object. */
static psimp_result psimp__ground_open(psimp__ground_run *R)
{
    size_t radius, k, last = (size_t)ceil(R->window / R->cell);
    psimp_result r;
    memcpy(R->a, R->zmin, R->nodes * sizeof(double));
    if ((r = psimp__ground_fill_low(R->ctx, R->a, R->known, R->g.nx, R->g.ny)) != PSIMP_OK) return r;
    memcpy(R->c, R->a, R->nodes * sizeof(double));
    memset(R->obj, 0, R->nodes);
    if (last < 1) last = 1;
    for (radius = 1; radius <= last; ++radius) {
        double thr = R->slope * (double)radius * R->cell;
        memcpy(R->b, R->a, R->nodes * sizeof(double));
        psimp__ground_morph(R->b, R->g.nx, R->g.ny, radius, 0, R->line, R->gs, R->hs);
        psimp__ground_morph(R->b, R->g.nx, R->g.ny, radius, 1, R->line, R->gs, R->hs);
        for (k = 0; k < R->nodes; ++k) {
            if (R->c[k] - R->b[k] > thr) R->obj[k] = 1;
            R->c[k] = R->b[k];
        }
        if (psimp__ground_progress(R->opt, 0.1 + 0.8 * (double)radius / (double)last)) return PSIMP_ERR_CANCELLED;
    }
    return PSIMP_OK;
}

/* The provisional terrain (the lowest points of the cells that are no object, filled) in R->a,
 * its slope (rise over run, central differences) in R->b. PSIMP_ERR_DEGENERATE: no such cell. */
static psimp_result psimp__ground_dtm(psimp__ground_run *R)
{
    size_t nx = R->g.nx, ny = R->g.ny, i, j, k;
    psimp_result r;
    for (k = 0; k < R->nodes; ++k) {
        R->obj[k] = R->known[k] && !R->obj[k]; /* reused: cells that keep their height */
        R->a[k] = R->zmin[k];
    }
    if ((r = psimp__terrain_fill(R->ctx, R->a, R->obj, nx, ny)) != PSIMP_OK) return r;
    for (j = 0; j < ny; ++j)
        for (i = 0; i < nx; ++i) {
            size_t il = i > 0 ? i - 1 : i, ir = i + 1 < nx ? i + 1 : i;
            size_t jl = j > 0 ? j - 1 : j, jr = j + 1 < ny ? j + 1 : j;
            double gx = ir > il ? (R->a[j * nx + ir] - R->a[j * nx + il]) / ((double)(ir - il) * R->cell) : 0.0;
            double gy = jr > jl ? (R->a[jr * nx + i] - R->a[jl * nx + i]) / ((double)(jr - jl) * R->cell) : 0.0;
            R->b[j * nx + i] = sqrt(gx * gx + gy * gy);
        }
    return PSIMP_OK;
}

static void psimp__ground_free(psimp__ground_run *R)
{
    size_t line = R->g.nx > R->g.ny ? R->g.nx : R->g.ny;
    psimp__free(R->ctx, R->zmin, R->nodes * sizeof(double));
    psimp__free(R->ctx, R->a, R->nodes * sizeof(double));
    psimp__free(R->ctx, R->b, R->nodes * sizeof(double));
    psimp__free(R->ctx, R->c, R->nodes * sizeof(double));
    psimp__free(R->ctx, R->line, line * sizeof(double));
    psimp__free(R->ctx, R->gs, line * sizeof(double));
    psimp__free(R->ctx, R->hs, line * sizeof(double));
    psimp__free(R->ctx, R->known, R->nodes);
    psimp__free(R->ctx, R->obj, R->nodes);
}

PSIMP_API psimp_result psimp_ground_filter(const psimp_pointcloud *cloud, const psimp_ground_options *opt, uint8_t *out_class)
{
    psimp_ground_options defaults = psimp_ground_options_default();
    psimp__ground_run R;
    double box[4];
    size_t i, n, line;
    psimp_result r;
    if (!opt) opt = &defaults;
    if (!cloud || !out_class || (cloud->count && !cloud->xyz)) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!(opt->cell >= 0.0) || !(opt->max_window >= 0.0) || !(opt->slope >= 0.0) ||
        !(opt->elevation_threshold >= 0.0) || !(opt->elevation_scale >= 0.0) || !psimp__isfinite(opt->cell) ||
        !psimp__isfinite(opt->max_window) || !psimp__isfinite(opt->slope) ||
        !psimp__isfinite(opt->elevation_threshold) || !psimp__isfinite(opt->elevation_scale))
        return PSIMP_ERR_INVALID_ARGUMENT;
    n = cloud->count;
    if (n == 0) return PSIMP_OK;
    if ((r = psimp__terrain_box(cloud->xyz, n, box)) != PSIMP_OK) return r;
    memset(&R, 0, sizeof R);
    R.cloud = cloud; R.opt = opt; R.ctx = opt->alloc_ctx;
    R.cell = opt->cell;
    if (R.cell == 0.0) {
        double sp;
        if ((r = psimp__terrain_spacing(R.ctx, cloud->xyz, n, NULL, box, &sp)) != PSIMP_OK) return r;
        /* SMRF's 1 m, coarser where the points are sparser than one a cell */
        R.cell = sp > 1.0 ? sp : 1.0;
    }
    if ((r = psimp__terrain_grid_fit(box, R.cell, opt->cell == 0.0 ? psimp__terrain_limit(n) : 0, &R.g)) != PSIMP_OK)
        return r;
    R.cell = R.g.cell;
    R.window = opt->max_window > 0.0 ? opt->max_window : 20.0;
    R.slope = opt->slope > 0.0 ? opt->slope : 0.15;
    /* the lowest point of a cell and the bilinear surface between cells drift from the ground
       with the cell: 0.3 m at SMRF's 1 m cell, where 0.5 took the low clutter (kerbs, cars'
       sills, bushes) for ground */
    R.et = opt->elevation_threshold > 0.0 ? opt->elevation_threshold : 0.3 * R.cell;
    R.es = opt->elevation_scale > 0.0 ? opt->elevation_scale : 1.25;
    R.nodes = R.g.nx * R.g.ny;
    line = R.g.nx > R.g.ny ? R.g.nx : R.g.ny;
    R.zmin = PSIMP__CAST(double *, psimp__alloc_array(R.ctx, R.nodes, sizeof(double)));
    R.a = PSIMP__CAST(double *, psimp__alloc_array(R.ctx, R.nodes, sizeof(double)));
    R.b = PSIMP__CAST(double *, psimp__alloc_array(R.ctx, R.nodes, sizeof(double)));
    R.c = PSIMP__CAST(double *, psimp__alloc_array(R.ctx, R.nodes, sizeof(double)));
    R.line = PSIMP__CAST(double *, psimp__alloc_array(R.ctx, line, sizeof(double)));
    R.gs = PSIMP__CAST(double *, psimp__alloc_array(R.ctx, line, sizeof(double)));
    R.hs = PSIMP__CAST(double *, psimp__alloc_array(R.ctx, line, sizeof(double)));
    R.known = PSIMP__CAST(unsigned char *, psimp__alloc_array(R.ctx, R.nodes, 1));
    R.obj = PSIMP__CAST(unsigned char *, psimp__alloc_array(R.ctx, R.nodes, 1));
    if (!R.zmin || !R.a || !R.b || !R.c || !R.line || !R.gs || !R.hs || !R.known || !R.obj) r = PSIMP_ERR_OUT_OF_MEMORY;
    if (r == PSIMP_OK && psimp__ground_progress(opt, 0.0)) r = PSIMP_ERR_CANCELLED;
    if (r == PSIMP_OK) r = psimp__ground_minimum(&R);
    if (r == PSIMP_OK) r = psimp__ground_open(&R);
    if (r == PSIMP_OK) r = psimp__ground_dtm(&R);
    if (r == PSIMP_OK && psimp__ground_progress(opt, 0.95)) r = PSIMP_ERR_CANCELLED;
    if (r == PSIMP_OK) {
        for (i = 0; i < n; ++i) {
            const double *p = cloud->xyz + 3 * i;
            double h = psimp__terrain_bilinear(R.a, &R.g, p[0], p[1]);
            double s = R.b[psimp__terrain_node(&R.g, p[0], p[1])];
            out_class[i] = fabs(p[2] - h) <= R.et + R.es * s ? 2 : 1;
        }
        if (psimp__ground_progress(opt, 1.0)) r = PSIMP_ERR_CANCELLED;
    } else if (r == PSIMP_ERR_DEGENERATE) { /* every cell an object: no ground */
        memset(out_class, 1, n);
        r = PSIMP_OK;
    }
    psimp__ground_free(&R);
    return r;
}

/* =========================================================================
 * >>segments   3D line segments and their projection to 2D (paper 4)     [impl]
 * =========================================================================
 * Works relative to the cloud's mean (UTM data) with two xy grids of point indices: one over all
 * points (support and height queries), one per region (its occupancy). Decisions where the paper
 * is silent: intersection support is binned along the line at the point spacing; a bin counts
 * when both regions have points within support_distance in it or its two neighbours; gaps longer
 * than `gap` split. Outlines: the occupancy cells of a region (one-cell holes filled) are traced
 * into loops (inside on the left), simplified by Douglas-Peucker, each piece fitted by total
 * least squares on its cells' points, then moved onto the edge of the region's points: at up to
 * 8 stations along it, the fixed point e = mean(s | s >= e - D) + D / 2 of the points' outward
 * offsets s (unbiased for a uniform density, insensitive to noise), and a line through them.
 * An outline piece with (almost) no points of other regions beyond it is the data extent (the
 * scan ends there), not an edge: dropped. Beyond the paper (our decision, a known urban pre-step):
 * segments closer than max(1 m, 4 spacing) form groups (buildings); within a group, directions
 * within snap_angle modulo 90 degrees of a greedy cluster (longest first) are snapped to the
 * cluster's length-weighted mean, so parallel/orthogonal lines are exact; short outline pieces of
 * minor clusters (corner cuts of the tracing) are dropped; near-collinear overlapping segments
 * are merged into one (exact duplicates of one edge only add slivers to the partition). */

typedef struct psimp__seg_grid {
    double x0, y0, cell;
    size_t nx, ny, npts;
    psimp_index *start;   /* nx * ny + 1 */
    psimp_index *pts;     /* npts point indices, by cell */
} psimp__seg_grid;

typedef struct psimp__seg_run {
    const psimp_pointcloud *cloud;
    const psimp_planes *pl;
    const psimp_segment_options *opt;
    void *ctx;
    double ref[3];
    double spacing, tau, gap, minlen, par_cos, cell, tol, step, band, link, snap, cut;
    size_t min_outline;          /* regions with fewer points give no outline */
    psimp_index *rstart, *rpts;  /* points of each region: rpts[rstart[r] .. rstart[r + 1]) */
    size_t nrpts;
    double *rbox;                /* 4 per region: local xmin, ymin, xmax, ymax */
    psimp__seg_grid all;
    /* scratch, reused */
    double *buf; size_t buf_cap;
    unsigned char *flags; size_t flags_cap;
    /* output */
    psimp_segment_set *out;
    size_t cap[4];               /* capacities of segments, provenance, likelihood, planes */
} psimp__seg_run;

static void psimp__seg_grid_free(void *ctx, psimp__seg_grid *g)
{
    if (g->start) psimp__free(ctx, g->start, (g->nx * g->ny + 1) * sizeof(psimp_index));
    psimp__free(ctx, g->pts, g->npts * sizeof(psimp_index));
    g->start = NULL; g->pts = NULL; g->npts = 0;
}

static size_t psimp__seg_cell_of(const psimp__seg_grid *g, double x, double y)
{
    double fx = (x - g->x0) / g->cell, fy = (y - g->y0) / g->cell;
    size_t ix = fx <= 0.0 ? 0 : (size_t)fx, iy = fy <= 0.0 ? 0 : (size_t)fy;
    if (ix >= g->nx) ix = g->nx - 1;
    if (iy >= g->ny) iy = g->ny - 1;
    return iy * g->nx + ix;
}

/* Grid of cell `cell` over the box (local xy, plus a margin) of the points idx[0, n)
 * (idx NULL: all points). The cell grows when the box would need more than 4 n + 4096 cells. */
static psimp_result psimp__seg_grid_build(psimp__seg_run *R, psimp__seg_grid *g, const psimp_index *idx, size_t n,
                                          const double *box, double cell)
{
    const double *xyz = R->cloud->xyz;
    double w = box[2] - box[0], h = box[3] - box[1];
    size_t i, cells;
    memset(g, 0, sizeof *g);
    if (!(cell > 0.0)) cell = 1.0;
    while ((w / cell + 4.0) * (h / cell + 4.0) > 4.0 * (double)n + 4096.0) cell *= 1.5;
    g->cell = cell;
    /* 1.5 cells of margin: border cells stay empty despite rounding (outline tracing needs it) */
    g->x0 = box[0] - 1.5 * cell; g->y0 = box[1] - 1.5 * cell;
    g->nx = (size_t)(w / cell) + 4; g->ny = (size_t)(h / cell) + 4;
    cells = g->nx * g->ny;
    g->start = PSIMP__CAST(psimp_index *, psimp__calloc_array(R->ctx, cells + 1, sizeof(psimp_index)));
    g->pts = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, n, sizeof(psimp_index)));
    g->npts = n;
    if (!g->start || (n && !g->pts)) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < n; ++i) {
        size_t p = idx ? idx[i] : i;
        g->start[psimp__seg_cell_of(g, xyz[3 * p] - R->ref[0], xyz[3 * p + 1] - R->ref[1]) + 1]++;
    }
    for (i = 0; i < cells; ++i) g->start[i + 1] += g->start[i];
    for (i = 0; i < n; ++i) { /* start[c] is the next free slot of cell c - 1 after the shift */
        size_t p = idx ? idx[i] : i;
        size_t c = psimp__seg_cell_of(g, xyz[3 * p] - R->ref[0], xyz[3 * p + 1] - R->ref[1]);
        g->pts[g->start[c]++] = (psimp_index)p;
    }
    for (i = cells; i > 0; --i) g->start[i] = g->start[i - 1];
    g->start[0] = 0;
    return PSIMP_OK;
}

/* Cell index range [*x0, *x1] x [*y0, *y1] covering a local box. */
static void psimp__seg_grid_range(const psimp__seg_grid *g, double bx0, double by0, double bx1, double by1,
                                  size_t *x0, size_t *y0, size_t *x1, size_t *y1)
{
    size_t a = psimp__seg_cell_of(g, bx0, by0), b = psimp__seg_cell_of(g, bx1, by1);
    *x0 = a % g->nx; *y0 = a / g->nx; *x1 = b % g->nx; *y1 = b / g->nx;
}

static psimp_result psimp__seg_push(psimp__seg_run *R, double x0, double y0, double x1, double y1, int prov,
                                    double lik, psimp_index pa, psimp_index pb)
{
    psimp_segment_set *o = R->out;
    size_t need = o->count + 1;
    psimp_result r = PSIMP_OK;
    if (!(psimp__isfinite(x0) && psimp__isfinite(y0) && psimp__isfinite(x1) && psimp__isfinite(y1))) return PSIMP_OK;
    r = PSIMP__GROW(R->ctx, o->segments, R->cap[0], need);
    if (r == PSIMP_OK) r = PSIMP__GROW(R->ctx, o->provenance, R->cap[1], need);
    if (r == PSIMP_OK) r = PSIMP__GROW(R->ctx, o->facade_likelihood, R->cap[2], need);
    if (r == PSIMP_OK) r = PSIMP__GROW(R->ctx, o->planes, R->cap[3], 2 * need);
    if (r != PSIMP_OK) return r;
    o->segments[o->count].x0 = x0 + R->ref[0]; o->segments[o->count].y0 = y0 + R->ref[1];
    o->segments[o->count].x1 = x1 + R->ref[0]; o->segments[o->count].y1 = y1 + R->ref[1];
    o->provenance[o->count] = prov;
    o->facade_likelihood[o->count] = lik < 0.0 ? 0.0 : lik > 1.0 ? 1.0 : lik;
    o->planes[2 * o->count] = pa;
    o->planes[2 * o->count + 1] = pb;
    o->count++;
    return PSIMP_OK;
}

static psimp_result psimp__seg_need_buf(psimp__seg_run *R, size_t n)
{
    return PSIMP__GROW(R->ctx, R->buf, R->buf_cap, n);
}
static psimp_result psimp__seg_need_flags(psimp__seg_run *R, size_t n)
{
    return PSIMP__GROW(R->ctx, R->flags, R->flags_cap, n);
}

/* Plane in local coordinates: n . p + d = 0 with p = world - ref. */
static double psimp__seg_local_d(const psimp__seg_run *R, const psimp_plane3 *p)
{
    return p->d + p->nx * R->ref[0] + p->ny * R->ref[1] + p->nz * R->ref[2];
}

/* Bins t values (buf: t, then 1 or 2 for the region) and pushes the covered runs. */
static psimp_result psimp__seg_runs(psimp__seg_run *R, size_t m, const double *x, const double *u,
                                    double lik, psimp_index a, psimp_index b)
{
    double tmin = R->buf[0], tmax = R->buf[0], bin = R->spacing;
    size_t i, nb, gapb, run0 = 0, last = 0;
    int in_run = 0;
    psimp_result r;
    for (i = 0; i < m; ++i) {
        if (R->buf[2 * i] < tmin) tmin = R->buf[2 * i];
        if (R->buf[2 * i] > tmax) tmax = R->buf[2 * i];
    }
    if ((tmax - tmin) / bin > 1048576.0) bin = (tmax - tmin) / 1048576.0;
    nb = (size_t)((tmax - tmin) / bin) + 1;
    r = psimp__seg_need_flags(R, 2 * nb);
    if (r != PSIMP_OK) return r;
    memset(R->flags, 0, 2 * nb);
    for (i = 0; i < m; ++i) {
        size_t k = (size_t)((R->buf[2 * i] - tmin) / bin);
        if (k >= nb) k = nb - 1;
        R->flags[k] |= (unsigned char)(R->buf[2 * i + 1] > 1.5 ? 2 : 1);
    }
    for (i = 0; i < nb; ++i) { /* covered: both regions within one bin */
        unsigned char f = R->flags[i];
        if (i > 0) f |= R->flags[i - 1] & 3;
        if (i + 1 < nb) f |= R->flags[i + 1] & 3;
        R->flags[nb + i] = (unsigned char)(f == 3);
    }
    gapb = (size_t)(R->gap / bin);
    for (i = 0; i <= nb; ++i) {
        int cov = i < nb && R->flags[nb + i];
        if (cov && !in_run) { in_run = 1; run0 = i; }
        if (cov) last = i;
        if (in_run && (i == nb || (!cov && i - last > gapb))) {
            double t0 = tmin + (double)run0 * bin, t1 = tmin + (double)(last + 1) * bin;
            in_run = 0;
            if (t1 - t0 >= R->minlen) {
                r = psimp__seg_push(R, x[0] + t0 * u[0], x[1] + t0 * u[1], x[0] + t1 * u[0], x[1] + t1 * u[1],
                                    PSIMP_SEGMENT_INTERSECTION, lik, a, b);
                if (r != PSIMP_OK) return r;
            }
        }
    }
    return PSIMP_OK;
}

/* Segments on the intersection line of adjacent planes a and b. */
static psimp_result psimp__seg_pair(psimp__seg_run *R, psimp_index a, psimp_index b)
{
    const psimp_detected_plane *A = &R->pl->planes[a], *B = &R->pl->planes[b];
    const double *xyz = R->cloud->xyz;
    double na[3], nb[3], u[3], x[3], c1[3], c2[3], c3[3], len, det, d1, d2, d3, m[3], box[4];
    size_t x0, y0, x1, y1, ix, iy, k, cnt = 0;
    psimp_result r;
    int i;
    na[0] = A->plane.nx; na[1] = A->plane.ny; na[2] = A->plane.nz;
    nb[0] = B->plane.nx; nb[1] = B->plane.ny; nb[2] = B->plane.nz;
    if (fabs(na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]) > R->par_cos) return PSIMP_OK;
    u[0] = na[1] * nb[2] - na[2] * nb[1]; u[1] = na[2] * nb[0] - na[0] * nb[2]; u[2] = na[0] * nb[1] - na[1] * nb[0];
    len = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    if (!(len > 0.0)) return PSIMP_OK;
    for (i = 0; i < 3; ++i) u[i] /= len;
    if (u[0] * u[0] + u[1] * u[1] < 0.01) return PSIMP_OK; /* near-vertical line: a point in 2D */
    for (i = 0; i < 3; ++i) m[i] = 0.5 * (A->centroid[i] + B->centroid[i]) - R->ref[i];
    /* the line's point nearest m: planes na.x = d1, nb.x = d2, u.x = d3 */
    d1 = -psimp__seg_local_d(R, &A->plane); d2 = -psimp__seg_local_d(R, &B->plane);
    d3 = u[0] * m[0] + u[1] * m[1] + u[2] * m[2];
    c1[0] = nb[1] * u[2] - nb[2] * u[1]; c1[1] = nb[2] * u[0] - nb[0] * u[2]; c1[2] = nb[0] * u[1] - nb[1] * u[0];
    c2[0] = u[1] * na[2] - u[2] * na[1]; c2[1] = u[2] * na[0] - u[0] * na[2]; c2[2] = u[0] * na[1] - u[1] * na[0];
    for (i = 0; i < 3; ++i) c3[i] = u[i] * len; /* na x nb */
    det = na[0] * c1[0] + na[1] * c1[1] + na[2] * c1[2];
    if (!(fabs(det) > 1e-12)) return PSIMP_OK;
    for (i = 0; i < 3; ++i) x[i] = (d1 * c1[i] + d2 * c2[i] + d3 * c3[i]) / det;
    /* support: points of a or b within tau of the line, inside both boxes (+ tau) */
    box[0] = (R->rbox[4 * a] > R->rbox[4 * b] ? R->rbox[4 * a] : R->rbox[4 * b]) - R->tau;
    box[1] = (R->rbox[4 * a + 1] > R->rbox[4 * b + 1] ? R->rbox[4 * a + 1] : R->rbox[4 * b + 1]) - R->tau;
    box[2] = (R->rbox[4 * a + 2] < R->rbox[4 * b + 2] ? R->rbox[4 * a + 2] : R->rbox[4 * b + 2]) + R->tau;
    box[3] = (R->rbox[4 * a + 3] < R->rbox[4 * b + 3] ? R->rbox[4 * a + 3] : R->rbox[4 * b + 3]) + R->tau;
    if (box[0] > box[2] || box[1] > box[3]) return PSIMP_OK;
    psimp__seg_grid_range(&R->all, box[0], box[1], box[2], box[3], &x0, &y0, &x1, &y1);
    for (iy = y0; iy <= y1; ++iy)
        for (ix = x0; ix <= x1; ++ix) {
            size_t c = iy * R->all.nx + ix;
            for (k = R->all.start[c]; k < R->all.start[c + 1]; ++k) {
                size_t p = R->all.pts[k];
                int32_t l = R->pl->labels[p];
                double v[3], t, d2v;
                if (l != (int32_t)a && l != (int32_t)b) continue;
                for (i = 0; i < 3; ++i) v[i] = xyz[3 * p + (size_t)i] - R->ref[i] - x[i];
                t = v[0] * u[0] + v[1] * u[1] + v[2] * u[2];
                d2v = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] - t * t;
                if (d2v > R->tau * R->tau) continue;
                r = psimp__seg_need_buf(R, 2 * cnt + 2);
                if (r != PSIMP_OK) return r;
                R->buf[2 * cnt] = t;
                R->buf[2 * cnt + 1] = l == (int32_t)a ? 1.0 : 2.0;
                cnt++;
            }
        }
    if (cnt < 4) return PSIMP_OK;
    return psimp__seg_runs(R, cnt, x, u, (A->kind == PSIMP_PLANE_VERTICAL || B->kind == PSIMP_PLANE_VERTICAL) ? 0.9 : 0.1, a, b);
}

static int psimp__seg_cmp_double(const void *a, const void *b, void *ctx)
{
    double x = *PSIMP__CAST(const double *, a), y = *PSIMP__CAST(const double *, b);
    (void)ctx;
    return x < y ? -1 : x > y ? 1 : 0;
}

/* The trace of a vertical plane: its points projected on the line, split at gaps. */
static psimp_result psimp__seg_facade(psimp__seg_run *R, psimp_index p)
{
    const psimp_detected_plane *P = &R->pl->planes[p];
    const double *xyz = R->cloud->xyz;
    size_t lo = R->rstart[p], hi = R->rstart[p + 1], n = hi - lo, i, s;
    double nx = P->plane.nx, ny = P->plane.ny, len = sqrt(nx * nx + ny * ny), c[2], dir[2];
    psimp_result r;
    if (n < 3 || !(len > 0.0)) return PSIMP_OK;
    c[0] = P->centroid[0] - R->ref[0]; c[1] = P->centroid[1] - R->ref[1];
    dir[0] = -ny / len; dir[1] = nx / len;
    r = psimp__seg_need_buf(R, n);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < n; ++i) {
        size_t q = R->rpts[lo + i];
        R->buf[i] = (xyz[3 * q] - R->ref[0] - c[0]) * dir[0] + (xyz[3 * q + 1] - R->ref[1] - c[1]) * dir[1];
    }
    r = psimp__sort(R->ctx, R->buf, n, sizeof(double), psimp__seg_cmp_double, NULL);
    if (r != PSIMP_OK) return r;
    for (s = 0, i = 1; i <= n; ++i) {
        if (i < n && R->buf[i] - R->buf[i - 1] <= R->gap) continue;
        if (i - s >= 3 && R->buf[i - 1] - R->buf[s] >= R->minlen) {
            double t0 = R->buf[s], t1 = R->buf[i - 1];
            r = psimp__seg_push(R, c[0] + t0 * dir[0], c[1] + t0 * dir[1], c[0] + t1 * dir[0], c[1] + t1 * dir[1],
                                PSIMP_SEGMENT_FACADE, 1.0, p, PSIMP_NONE);
            if (r != PSIMP_OK) return r;
        }
        s = i;
    }
    return PSIMP_OK;
}

/* ---- region outlines ---- */

typedef struct psimp__seg_loop {
    size_t n, cap_v, cap_c, cap_b, nb, cap_s;
    size_t *v;       /* n loop vertices, corner index vy * (nx + 1) + vx */
    size_t *cell;    /* n cells left of the loop's unit edges */
    size_t *brk;     /* nb Douglas-Peucker breakpoints (vertex positions), sorted */
    size_t *stack;
} psimp__seg_loop;

static void psimp__seg_loop_free(void *ctx, psimp__seg_loop *L)
{
    psimp__free(ctx, L->v, L->cap_v * sizeof(size_t));
    psimp__free(ctx, L->cell, L->cap_c * sizeof(size_t));
    psimp__free(ctx, L->brk, L->cap_b * sizeof(size_t));
    psimp__free(ctx, L->stack, L->cap_s * sizeof(size_t));
}

static int psimp__seg_occ(const psimp__seg_grid *g, size_t c) { return g->start[c + 1] > g->start[c]; }
#define PSIMP__SEG_OCC 16u /* flags bit: occupied after hole filling; bits 0..3: sides visited */

/* Follows the outline from (cell c, side s) with the occupied cells on the left (sides S, E, N,
 * W = 0..3; at a vertex: left turn, else straight, else right turn). Marks visited sides. */
static psimp_result psimp__seg_trace(void *ctx, const psimp__seg_grid *g, unsigned char *vis, size_t c, int s,
                                     psimp__seg_loop *L)
{
    static const int dx[4] = {1, 0, -1, 0}, dy[4] = {0, 1, 0, -1}, vx[4] = {0, 1, 1, 0}, vy[4] = {0, 0, 1, 1};
    size_t cc = c, limit = 4 * g->nx * g->ny;
    int ss = s;
    psimp_result r;
    L->n = 0;
    do {
        ptrdiff_t nx = (ptrdiff_t)g->nx, dir, left;
        size_t al, ar;
        if (L->n >= limit) return PSIMP_ERR_INTERNAL;
        vis[cc] = (unsigned char)(vis[cc] | (1u << ss));
        r = PSIMP__GROW(ctx, L->v, L->cap_v, L->n + 1);
        if (r == PSIMP_OK) r = PSIMP__GROW(ctx, L->cell, L->cap_c, L->n + 1);
        if (r != PSIMP_OK) return r;
        L->v[L->n] = (cc / g->nx + (size_t)vy[ss]) * (g->nx + 1) + cc % g->nx + (size_t)vx[ss];
        L->cell[L->n++] = cc;
        dir = dx[ss] + dy[ss] * nx;
        left = dx[(ss + 1) % 4] + dy[(ss + 1) % 4] * nx;
        al = (size_t)((ptrdiff_t)cc + dir);
        ar = (size_t)((ptrdiff_t)cc + dir - left);
        if (!(vis[al] & PSIMP__SEG_OCC)) ss = (ss + 1) % 4;
        else if (!(vis[ar] & PSIMP__SEG_OCC)) cc = al;
        else { cc = ar; ss = (ss + 3) % 4; }
    } while (cc != c || ss != s);
    return PSIMP_OK;
}

static void psimp__seg_vertex(const psimp__seg_grid *g, size_t v, double *x, double *y)
{
    *x = g->x0 + (double)(v % (g->nx + 1)) * g->cell;
    *y = g->y0 + (double)(v / (g->nx + 1)) * g->cell;
}

/* Douglas-Peucker on the closed loop; breakpoints sorted in L->brk (first is 0). */
static psimp_result psimp__seg_simplify(void *ctx, const psimp__seg_grid *g, psimp__seg_loop *L, double tol)
{
    size_t n = L->n, i, f = 0, ns = 0;
    double x0, y0, best = -1.0;
    psimp_result r;
    L->nb = 0;
    psimp__seg_vertex(g, L->v[0], &x0, &y0);
    for (i = 1; i < n; ++i) {
        double x, y;
        psimp__seg_vertex(g, L->v[i], &x, &y);
        if ((x - x0) * (x - x0) + (y - y0) * (y - y0) > best) { best = (x - x0) * (x - x0) + (y - y0) * (y - y0); f = i; }
    }
    r = PSIMP__GROW(ctx, L->brk, L->cap_b, 2);
    if (r == PSIMP_OK) r = PSIMP__GROW(ctx, L->stack, L->cap_s, 4);
    if (r != PSIMP_OK) return r;
    L->brk[L->nb++] = 0;
    if (f == 0) return PSIMP_OK;
    L->brk[L->nb++] = f;
    L->stack[ns++] = 0; L->stack[ns++] = f; L->stack[ns++] = f; L->stack[ns++] = n;
    while (ns) {
        size_t j = L->stack[--ns], a = L->stack[--ns], k, kbest = 0;
        double ax, ay, bx, by, ux, uy, len, dmax = 0.0;
        if (j - a < 2) continue;
        psimp__seg_vertex(g, L->v[a], &ax, &ay);
        psimp__seg_vertex(g, L->v[j % n], &bx, &by);
        ux = bx - ax; uy = by - ay; len = sqrt(ux * ux + uy * uy);
        for (k = a + 1; k < j; ++k) {
            double x, y, d;
            psimp__seg_vertex(g, L->v[k], &x, &y);
            d = len > 0.0 ? fabs((x - ax) * uy - (y - ay) * ux) / len : sqrt((x - ax) * (x - ax) + (y - ay) * (y - ay));
            if (d > dmax) { dmax = d; kbest = k; }
        }
        if (dmax <= tol) continue;
        r = PSIMP__GROW(ctx, L->brk, L->cap_b, L->nb + 1);
        if (r == PSIMP_OK) r = PSIMP__GROW(ctx, L->stack, L->cap_s, ns + 4);
        if (r != PSIMP_OK) return r;
        L->brk[L->nb++] = kbest;
        L->stack[ns++] = a; L->stack[ns++] = kbest; L->stack[ns++] = kbest; L->stack[ns++] = j;
    }
    for (i = 1; i < L->nb; ++i) { /* insertion sort: few breakpoints */
        size_t v = L->brk[i], j = i;
        while (j > 0 && L->brk[j - 1] > v) { L->brk[j] = L->brk[j - 1]; --j; }
        L->brk[j] = v;
    }
    return PSIMP_OK;
}

/* Total least squares line of the points in the piece's cells: centre c, unit direction u. */
static int psimp__seg_fit_piece(const psimp__seg_run *R, const psimp__seg_grid *g, const psimp__seg_loop *L,
                                size_t ia, size_t ib, double *c, double *u)
{
    const double *xyz = R->cloud->xyz;
    double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0, cnt = 0, mx, my, a, b, d, ang;
    size_t e, k, prev = (size_t)-1;
    for (e = ia; e < ib; ++e) {
        size_t cell = L->cell[e % L->n];
        if (cell == prev) continue;
        prev = cell;
        for (k = g->start[cell]; k < g->start[cell + 1]; ++k) {
            size_t p = g->pts[k];
            double x = xyz[3 * p] - R->ref[0] - g->x0, y = xyz[3 * p + 1] - R->ref[1] - g->y0;
            sx += x; sy += y; sxx += x * x; sxy += x * y; syy += y * y; cnt += 1.0;
        }
    }
    if (cnt < 3.0) return 0;
    mx = sx / cnt; my = sy / cnt;
    a = sxx / cnt - mx * mx; b = sxy / cnt - mx * my; d = syy / cnt - my * my;
    ang = 0.5 * atan2(2.0 * b, a - d); /* major axis of the 2x2 covariance */
    u[0] = cos(ang); u[1] = sin(ang);
    c[0] = mx + g->x0; c[1] = my + g->y0;
    return 1;
}

/* Offset e (along the outward normal nout, from c) of the region's edge beside t in [lo, hi]:
 * the fixed point of e = mean(s | s >= e - D) + D / 2 over the region's points there. Returns 1
 * when enough points were found (else e is left). */
static int psimp__seg_edge_offset(psimp__seg_run *R, const psimp__seg_grid *g, const double *c, const double *u,
                                  const double *nout, double lo, double hi, double *e, psimp_result *res)
{
    const double *xyz = R->cloud->xyz;
    double D = R->band, bx[4], pa[2], pb[2], emax = -1e300, est;
    size_t x0, y0, x1, y1, ix, iy, k, m = 0, it;
    pa[0] = c[0] + lo * u[0]; pa[1] = c[1] + lo * u[1]; pb[0] = c[0] + hi * u[0]; pb[1] = c[1] + hi * u[1];
    bx[0] = (pa[0] < pb[0] ? pa[0] : pb[0]) - 3.0 * D; bx[2] = (pa[0] > pb[0] ? pa[0] : pb[0]) + 3.0 * D;
    bx[1] = (pa[1] < pb[1] ? pa[1] : pb[1]) - 3.0 * D; bx[3] = (pa[1] > pb[1] ? pa[1] : pb[1]) + 3.0 * D;
    psimp__seg_grid_range(g, bx[0], bx[1], bx[2], bx[3], &x0, &y0, &x1, &y1);
    for (iy = y0; iy <= y1; ++iy)
        for (ix = x0; ix <= x1; ++ix)
            for (k = g->start[iy * g->nx + ix]; k < g->start[iy * g->nx + ix + 1]; ++k) {
                size_t p = g->pts[k];
                double x = xyz[3 * p] - R->ref[0] - c[0], y = xyz[3 * p + 1] - R->ref[1] - c[1];
                double t = x * u[0] + y * u[1], s = x * nout[0] + y * nout[1];
                if (t < lo || t > hi || s < -3.0 * D || s > 2.0 * D) continue;
                *res = psimp__seg_need_buf(R, m + 1);
                if (*res != PSIMP_OK) return 0;
                R->buf[m++] = s;
                if (s > emax) emax = s;
            }
    if (m < 6) return 0;
    est = emax;
    for (it = 0; it < 24; ++it) {
        double sum = 0.0, cnt = 0.0, ne;
        for (k = 0; k < m; ++k) if (R->buf[k] >= est - D) { sum += R->buf[k]; cnt += 1.0; }
        if (cnt < 3.0) return 0;
        ne = sum / cnt + 0.5 * D;
        if (fabs(ne - est) < 1e-4 * D) { est = ne; break; }
        est = ne;
    }
    *e = est;
    return 1;
}

/* Moves the line (c, u) onto the region's edge: edge offsets at up to 8 stations along the piece,
 * a least-squares line e = alpha + beta t through them (so a tilted first fit is corrected). */
static psimp_result psimp__seg_to_edge(psimp__seg_run *R, const psimp__seg_grid *g, double *c, double *u,
                                       double *nout, const double *pa, const double *pb)
{
    double D = R->band;
    psimp_result r = PSIMP_OK;
    int pass;
    for (pass = 0; pass < 3; ++pass) {
        double ta = (pa[0] - c[0]) * u[0] + (pa[1] - c[1]) * u[1], tb = (pb[0] - c[0]) * u[0] + (pb[1] - c[1]) * u[1];
        double lo = ta + 0.25 * D, hi = tb - 0.25 * D, st = 0, se = 0, stt = 0, ste = 0, nv = 0, w, alpha, beta, len;
        int ns, i;
        if (hi - lo < D) { lo = ta; hi = tb; }
        ns = (int)((hi - lo) / (1.2 * D));
        if (ns < 1) ns = 1;
        if (ns > 8) ns = 8;
        w = (hi - lo) / ns;
        for (i = 0; i < ns; ++i) {
            double e, t0 = lo + i * w;
            if (!psimp__seg_edge_offset(R, g, c, u, nout, t0, t0 + w, &e, &r)) { if (r != PSIMP_OK) return r; continue; }
            st += t0 + 0.5 * w; se += e; stt += (t0 + 0.5 * w) * (t0 + 0.5 * w); ste += (t0 + 0.5 * w) * e; nv += 1.0;
        }
        if (nv < 1.0) break;
        if (nv < 2.0 || nv * stt - st * st <= 0.0) { c[0] += se / nv * nout[0]; c[1] += se / nv * nout[1]; break; }
        beta = (nv * ste - st * se) / (nv * stt - st * st);
        alpha = (se - beta * st) / nv;
        c[0] += alpha * nout[0]; c[1] += alpha * nout[1];
        u[0] += beta * nout[0]; u[1] += beta * nout[1];
        len = sqrt(u[0] * u[0] + u[1] * u[1]);
        u[0] /= len; u[1] /= len;
        nout[0] = u[1]; nout[1] = -u[0];
        if (fabs(beta) < 1e-3) break;
    }
    return r;
}

/* Facade likelihood of an outline: share of the points just outside it whose height differs
 * from the region's plane by more than step_height (0.7 when nothing is outside). */
static double psimp__seg_outline_likelihood(const psimp__seg_run *R, psimp_index reg, const double *c, const double *u,
                                            const double *nout, double e, double ta, double tb, double *outside)
{
    const psimp_detected_plane *P = &R->pl->planes[reg];
    const psimp__seg_grid *g = &R->all;
    const double *xyz = R->cloud->xyz;
    double D = R->band, bx[4], pa[2], pb[2], nz = P->plane.nz, dl = psimp__seg_local_d(R, &P->plane), tot = 0, steps = 0;
    size_t x0, y0, x1, y1, ix, iy, k;
    pa[0] = c[0] + ta * u[0] + e * nout[0]; pa[1] = c[1] + ta * u[1] + e * nout[1];
    pb[0] = c[0] + tb * u[0] + e * nout[0]; pb[1] = c[1] + tb * u[1] + e * nout[1];
    bx[0] = (pa[0] < pb[0] ? pa[0] : pb[0]) - D; bx[2] = (pa[0] > pb[0] ? pa[0] : pb[0]) + D;
    bx[1] = (pa[1] < pb[1] ? pa[1] : pb[1]) - D; bx[3] = (pa[1] > pb[1] ? pa[1] : pb[1]) + D;
    *outside = 0.0;
    psimp__seg_grid_range(g, bx[0], bx[1], bx[2], bx[3], &x0, &y0, &x1, &y1);
    for (iy = y0; iy <= y1; ++iy)
        for (ix = x0; ix <= x1; ++ix)
            for (k = g->start[iy * g->nx + ix]; k < g->start[iy * g->nx + ix + 1]; ++k) {
                size_t p = g->pts[k];
                double x = xyz[3 * p] - R->ref[0], y = xyz[3 * p + 1] - R->ref[1], z = xyz[3 * p + 2] - R->ref[2];
                double t = (x - c[0]) * u[0] + (y - c[1]) * u[1], s = (x - c[0]) * nout[0] + (y - c[1]) * nout[1] - e;
                double zp;
                if (t < ta || t > tb || s < 0.5 * R->spacing || s > D || R->pl->labels[p] == (int32_t)reg) continue;
                *outside += 1.0;
                if (fabs(nz) < 0.1) continue;
                zp = -(P->plane.nx * x + P->plane.ny * y + dl) / nz;
                tot += 1.0;
                if (fabs(z - zp) > R->step) steps += 1.0;
            }
    if (fabs(nz) < 0.1) return 0.5;
    return tot > 0.0 ? 0.2 + 0.7 * steps / tot : 0.7;
}

/* One simplified piece of a loop: fit, move to the edge, push. */
static psimp_result psimp__seg_piece(psimp__seg_run *R, const psimp__seg_grid *g, const psimp__seg_loop *L,
                                     size_t ia, size_t ib, psimp_index reg)
{
    double pa[2], pb[2], c[2], u[2], nout[2], ta, tb, lik, outside, expect;
    psimp_result r;
    psimp__seg_vertex(g, L->v[ia % L->n], &pa[0], &pa[1]);
    psimp__seg_vertex(g, L->v[ib % L->n], &pb[0], &pb[1]);
    if (sqrt((pb[0] - pa[0]) * (pb[0] - pa[0]) + (pb[1] - pa[1]) * (pb[1] - pa[1])) < R->minlen) return PSIMP_OK;
    if (!psimp__seg_fit_piece(R, g, L, ia, ib, c, u)) return PSIMP_OK;
    if (u[0] * (pb[0] - pa[0]) + u[1] * (pb[1] - pa[1]) < 0.0) { u[0] = -u[0]; u[1] = -u[1]; }
    {   /* a short piece's cells can be as deep as long: trust the chord beyond 20 degrees */
        double cx = pb[0] - pa[0], cy = pb[1] - pa[1], cl = sqrt(cx * cx + cy * cy);
        if ((u[0] * cx + u[1] * cy) < 0.94 * cl) { u[0] = cx / cl; u[1] = cy / cl; }
    }
    nout[0] = u[1]; nout[1] = -u[0]; /* inside is on the left */
    r = psimp__seg_to_edge(R, g, c, u, nout, pa, pb);
    if (r != PSIMP_OK) return r;
    if (u[0] * (pb[0] - pa[0]) + u[1] * (pb[1] - pa[1]) < 0.94 * sqrt((pb[0] - pa[0]) * (pb[0] - pa[0]) + (pb[1] - pa[1]) * (pb[1] - pa[1])))
        return PSIMP_OK; /* the edge refit turned away from the outline: not a straight piece */
    /* the outline's corners are cell corners: half a cell more at each end (the kinetic
     * partition extends segments anyway, a short one loses its corner) */
    ta = (pa[0] - c[0]) * u[0] + (pa[1] - c[1]) * u[1] - 0.5 * g->cell;
    tb = (pb[0] - c[0]) * u[0] + (pb[1] - c[1]) * u[1] + 0.5 * g->cell;
    if (tb - ta < R->minlen) return PSIMP_OK;
    lik = psimp__seg_outline_likelihood(R, reg, c, u, nout, 0.0, ta, tb, &outside);
    /* the region meets the data extent (nothing beyond it: the scan ends): not a building edge */
    expect = (tb - ta) * (R->band - 0.5 * R->spacing) / (R->spacing * R->spacing);
    if (outside < 0.05 * expect) return PSIMP_OK;
    return psimp__seg_push(R, c[0] + ta * u[0], c[1] + ta * u[1], c[0] + tb * u[0], c[1] + tb * u[1],
                           PSIMP_SEGMENT_BOUNDARY, lik, reg, PSIMP_NONE);
}

/* Occupancy of the region grid in R->flags: occupied cells, plus empty cells with at least
 * three occupied side neighbours (one-cell holes of the sampling are not outlines). */
static void psimp__seg_occupancy(const psimp__seg_grid *g, unsigned char *flags)
{
    size_t c, cells = g->nx * g->ny;
    for (c = 0; c < cells; ++c) flags[c] = psimp__seg_occ(g, c) ? (unsigned char)PSIMP__SEG_OCC : 0;
    for (c = g->nx; c + g->nx < cells; ++c) {
        int nb;
        if (flags[c] || c % g->nx == 0 || c % g->nx == g->nx - 1) continue;
        nb = psimp__seg_occ(g, c - 1) + psimp__seg_occ(g, c + 1) + psimp__seg_occ(g, c - g->nx) + psimp__seg_occ(g, c + g->nx);
        if (nb >= 3) flags[c] = 2 * PSIMP__SEG_OCC; /* marked apart first: the rule reads counts only */
    }
    for (c = 0; c < cells; ++c) if (flags[c]) flags[c] = (unsigned char)PSIMP__SEG_OCC;
}

/* 1 when the loop's box is at least `size` wide or high. */
static int psimp__seg_loop_big(const psimp__seg_grid *g, const psimp__seg_loop *L, double size)
{
    size_t i, w = g->nx + 1, x0 = L->v[0] % w, x1 = x0, y0 = L->v[0] / w, y1 = y0;
    for (i = 1; i < L->n; ++i) {
        size_t x = L->v[i] % w, y = L->v[i] / w;
        if (x < x0) x0 = x;
        if (x > x1) x1 = x;
        if (y < y0) y0 = y;
        if (y > y1) y1 = y;
    }
    return (double)(x1 - x0) * g->cell >= size || (double)(y1 - y0) * g->cell >= size;
}

/* Outlines of region reg: occupancy grid, loops, simplification, pieces. Regions of fewer than
 * min_outline points (about (2 min_length)^2 / 2 of area) and loops smaller than two minimum
 * lengths across (specks, small holes) give none. */
static psimp_result psimp__seg_outline(psimp__seg_run *R, psimp_index reg, psimp__seg_loop *L)
{
    static const int dx[4] = {0, 1, 0, -1}, dy[4] = {-1, 0, 1, 0};
    psimp__seg_grid g;
    size_t cells, c, lo = R->rstart[reg], n = R->rstart[reg + 1] - lo, b;
    psimp_result r;
    int s;
    if (n < R->min_outline) return PSIMP_OK;
    r = psimp__seg_grid_build(R, &g, R->rpts + lo, n, R->rbox + 4 * (size_t)reg, R->cell);
    cells = g.nx * g.ny;
    if (r == PSIMP_OK) r = psimp__seg_need_flags(R, cells);
    if (r == PSIMP_OK) psimp__seg_occupancy(&g, R->flags);
    for (c = 0; r == PSIMP_OK && c < cells; ++c) {
        if (!(R->flags[c] & PSIMP__SEG_OCC)) continue;
        if (c < g.nx || c >= cells - g.nx || c % g.nx == 0 || c % g.nx == g.nx - 1) continue; /* defensive */
        for (s = 0; s < 4 && r == PSIMP_OK; ++s) {
            size_t nb = (size_t)((ptrdiff_t)c + dx[s] + dy[s] * (ptrdiff_t)g.nx);
            if ((R->flags[nb] & PSIMP__SEG_OCC) || (R->flags[c] & (1u << s))) continue;
            r = psimp__seg_trace(R->ctx, &g, R->flags, c, s, L);
            if (r != PSIMP_OK || !psimp__seg_loop_big(&g, L, 2.0 * R->minlen)) continue;
            r = psimp__seg_simplify(R->ctx, &g, L, R->tol);
            for (b = 0; r == PSIMP_OK && b < L->nb; ++b)
                r = psimp__seg_piece(R, &g, L, L->brk[b], b + 1 < L->nb ? L->brk[b + 1] : L->n, reg);
        }
    }
    psimp__seg_grid_free(R->ctx, &g);
    return r;
}

/* ---- regularization and merging (our decision beyond the paper) ---- */

#define PSIMP__SEG_REG_MAX 8000   /* more segments: no regularization (the pair loops are quadratic) */
#define PSIMP__SEG_PI 3.14159265358979323846

static int psimp__seg_find(psimp_index *par, psimp_index i)
{
    while (par[i] != i) { par[i] = par[par[i]]; i = par[i]; }
    return (int)i;
}

/* Distance between two 2D segments (0 when they cross). */
static double psimp__seg_dist(const psimp_segment2 *a, const psimp_segment2 *b)
{
    const psimp_segment2 *s[2];
    double best = 1e300, d1, d2, d3, d4;
    int k;
    s[0] = a; s[1] = b;
    d1 = (a->x1 - a->x0) * (b->y0 - a->y0) - (a->y1 - a->y0) * (b->x0 - a->x0);
    d2 = (a->x1 - a->x0) * (b->y1 - a->y0) - (a->y1 - a->y0) * (b->x1 - a->x0);
    d3 = (b->x1 - b->x0) * (a->y0 - b->y0) - (b->y1 - b->y0) * (a->x0 - b->x0);
    d4 = (b->x1 - b->x0) * (a->y1 - b->y0) - (b->y1 - b->y0) * (a->x1 - b->x0);
    if (d1 * d2 < 0.0 && d3 * d4 < 0.0) return 0.0;
    for (k = 0; k < 4; ++k) {
        const psimp_segment2 *g = s[k / 2 ? 0 : 1], *p = s[k / 2];
        double px = (k & 1) ? p->x1 : p->x0, py = (k & 1) ? p->y1 : p->y0;
        double vx = g->x1 - g->x0, vy = g->y1 - g->y0, l2 = vx * vx + vy * vy, t, dx, dy;
        t = l2 > 0.0 ? ((px - g->x0) * vx + (py - g->y0) * vy) / l2 : 0.0;
        t = t < 0.0 ? 0.0 : t > 1.0 ? 1.0 : t;
        dx = px - g->x0 - t * vx; dy = py - g->y0 - t * vy;
        if (dx * dx + dy * dy < best) best = dx * dx + dy * dy;
    }
    return sqrt(best);
}

typedef struct psimp__seg_key { psimp_index comp; double len; psimp_index i; } psimp__seg_key;

static int psimp__seg_cmp_key(const void *a, const void *b, void *ctx)
{
    const psimp__seg_key *x = PSIMP__CAST(const psimp__seg_key *, a), *y = PSIMP__CAST(const psimp__seg_key *, b);
    (void)ctx;
    if (x->comp != y->comp) return x->comp < y->comp ? -1 : 1;
    if (x->len != y->len) return x->len > y->len ? -1 : 1;
    return x->i < y->i ? -1 : x->i > y->i ? 1 : 0;
}

/* Angle of segment i modulo 90 degrees, in [0, pi/2). */
static double psimp__seg_ang90(const psimp_segment2 *s)
{
    double a = atan2(s->y1 - s->y0, s->x1 - s->x0);
    a = fmod(a, 0.5 * PSIMP__SEG_PI);
    if (a < 0.0) a += 0.5 * PSIMP__SEG_PI;
    return a;
}

static double psimp__seg_adiff90(double a, double b)
{
    double d = fabs(a - b);
    return d > 0.25 * PSIMP__SEG_PI ? 0.5 * PSIMP__SEG_PI - d : d;
}

/* Rotates segment s about its midpoint onto the line direction theta or theta + 90 degrees,
 * whichever is nearer; both use the same (cos, sin) pair so orthogonality is exact. */
static void psimp__seg_snap(psimp_segment2 *s, double ct, double st)
{
    double mx = 0.5 * (s->x0 + s->x1), my = 0.5 * (s->y0 + s->y1), vx = s->x1 - s->x0, vy = s->y1 - s->y0;
    double h = 0.5 * sqrt(vx * vx + vy * vy), ux, uy;
    if (fabs(vx * ct + vy * st) >= fabs(vy * ct - vx * st)) { ux = ct; uy = st; } else { ux = -st; uy = ct; }
    if (vx * ux + vy * uy < 0.0) { ux = -ux; uy = -uy; }
    s->x0 = mx - h * ux; s->y0 = my - h * uy; s->x1 = mx + h * ux; s->y1 = my + h * uy;
}

/* Groups segments closer than `link` (buildings), then within each group greedily clusters
 * directions modulo 90 degrees around the longest unassigned segment (within `snap` radians),
 * and snaps each member to the cluster's length-weighted mean direction. */
static psimp_result psimp__seg_regularize(psimp__seg_run *R, size_t n, double link, double snap)
{
    psimp_segment2 *S = R->out->segments;
    psimp_index *par = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, n ? n : 1, sizeof(psimp_index)));
    psimp__seg_key *key = PSIMP__CAST(psimp__seg_key *, psimp__alloc_array(R->ctx, n ? n : 1, sizeof(psimp__seg_key)));
    unsigned char *done = PSIMP__CAST(unsigned char *, psimp__calloc_array(R->ctx, n ? n : 1, 1));
    psimp_result r = PSIMP_OK;
    size_t i, j, a, b;
    int pass;
    if (!par || !key || !done) { r = PSIMP_ERR_OUT_OF_MEMORY; goto out; }
    for (i = 0; i < n; ++i) par[i] = (psimp_index)i;
    for (i = 0; i < n; ++i)
        for (j = i + 1; j < n; ++j)
            if (psimp__seg_dist(&S[i], &S[j]) < link) {
                int ri = psimp__seg_find(par, (psimp_index)i), rj = psimp__seg_find(par, (psimp_index)j);
                if (ri != rj) par[ri > rj ? ri : rj] = (psimp_index)(ri < rj ? ri : rj);
            }
    for (i = 0; i < n; ++i) {
        key[i].comp = (psimp_index)psimp__seg_find(par, (psimp_index)i);
        key[i].len = sqrt((S[i].x1 - S[i].x0) * (S[i].x1 - S[i].x0) + (S[i].y1 - S[i].y0) * (S[i].y1 - S[i].y0));
        key[i].i = (psimp_index)i;
    }
    if ((r = psimp__sort(R->ctx, key, n, sizeof *key, psimp__seg_cmp_key, NULL)) != PSIMP_OK) goto out;
    for (a = 0; a < n; a = b) {
        double wmax = 0.0;
        for (b = a; b < n && key[b].comp == key[a].comp; ++b) {}
        for (i = a; i < b; ++i) {
            double t0, sc = 0.0, ss = 0.0, th, ct, st, w = 0.0;
            if (done[i]) continue;
            t0 = psimp__seg_ang90(&S[key[i].i]);
            for (pass = 0; pass < 2; ++pass) { /* members around the seed, then around their mean */
                sc = ss = w = 0.0;
                for (j = i; j < b; ++j) {
                    double aj;
                    if (done[j]) continue;
                    aj = psimp__seg_ang90(&S[key[j].i]);
                    if (psimp__seg_adiff90(aj, t0) > snap) continue;
                    sc += key[j].len * cos(4.0 * aj); ss += key[j].len * sin(4.0 * aj);
                    w += key[j].len;
                }
                th = 0.25 * atan2(ss, sc);
                if (th < 0.0) th += 0.5 * PSIMP__SEG_PI;
                if (pass == 0) t0 = th;
            }
            if (w > wmax) wmax = w; /* the first cluster (longest seed) is nearly always the heaviest */
            ct = cos(th); st = sin(th);
            for (j = i; j < b; ++j) {
                if (done[j] || psimp__seg_adiff90(psimp__seg_ang90(&S[key[j].i]), t0) > snap) continue;
                done[j] = 1;
                psimp__seg_snap(&S[key[j].i], ct, st);
                /* a short outline piece off every main direction of its building is a corner cut
                 * of the occupancy tracing, not an edge: dropped (provenance -1, compacted later) */
                if (w < 0.2 * wmax && key[j].len < R->cut && R->out->provenance[key[j].i] == PSIMP_SEGMENT_BOUNDARY)
                    R->out->provenance[key[j].i] = -1;
            }
        }
    }
out:
    psimp__free(R->ctx, par, (n ? n : 1) * sizeof(psimp_index));
    psimp__free(R->ctx, key, (n ? n : 1) * sizeof(psimp__seg_key));
    psimp__free(R->ctx, done, n ? n : 1);
    return r;
}

/* Merges j into i when they are parallel (within 2 degrees), j's ends lie within `dist` of i's
 * line and their extents overlap or touch: one segment over the union, at the length-weighted
 * mean offset, along the leading one's direction, with its provenance and planes (the leading
 * one: an intersection or facade over an outline piece, else the longer). Returns 1 if merged. */
static int psimp__seg_try_merge(psimp__seg_run *R, size_t i, size_t j, double dist)
{
    psimp_segment_set *o = R->out;
    psimp_segment2 *A = &o->segments[i], *B = &o->segments[j];
    double ax = A->x1 - A->x0, ay = A->y1 - A->y0, bx = B->x1 - B->x0, by = B->y1 - B->y0;
    double la = sqrt(ax * ax + ay * ay), lb = sqrt(bx * bx + by * by), ux, uy, nx, ny, ox, oy;
    double ta0, ta1, tb0, tb1, ea, eb, e, lo, hi, tmp;
    /* the longer one leads, but a plane intersection or a facade trace (exact lines) leads an
     * outline piece (a traced approximation) whatever their lengths */
    int pa = o->provenance[i] == PSIMP_SEGMENT_BOUNDARY, pb = o->provenance[j] == PSIMP_SEGMENT_BOUNDARY;
    int refb = pa != pb ? pa : lb > la;
    if (!(la > 0.0) || !(lb > 0.0)) return 0;
    if (fabs(ax * by - ay * bx) > sin(2.0 * PSIMP__SEG_PI / 180.0) * la * lb) return 0;
    if (refb) { ux = bx / lb; uy = by / lb; } else { ux = ax / la; uy = ay / la; }
    nx = -uy; ny = ux;
    ox = A->x0; oy = A->y0; /* local origin: UTM magnitudes */
    ta0 = 0.0; ta1 = ax * ux + ay * uy;
    tb0 = (B->x0 - ox) * ux + (B->y0 - oy) * uy; tb1 = (B->x1 - ox) * ux + (B->y1 - oy) * uy;
    ea = 0.5 * (ax * nx + ay * ny);
    {
        double e0 = (B->x0 - ox) * nx + (B->y0 - oy) * ny, e1 = (B->x1 - ox) * nx + (B->y1 - oy) * ny;
        if (fabs(e0 - ea) > dist || fabs(e1 - ea) > dist || fabs(-ea) > dist) return 0;
        if (fabs(ax * nx + ay * ny) > dist) return 0;
        eb = 0.5 * (e0 + e1);
    }
    if (ta0 > ta1) { tmp = ta0; ta0 = ta1; ta1 = tmp; }
    if (tb0 > tb1) { tmp = tb0; tb0 = tb1; tb1 = tmp; }
    if (tb0 > ta1 + R->spacing || ta0 > tb1 + R->spacing) return 0;
    e = (la * ea + lb * eb) / (la + lb);
    lo = ta0 < tb0 ? ta0 : tb0; hi = ta1 > tb1 ? ta1 : tb1;
    if (refb) { /* keep the leading one's provenance and planes */
        o->provenance[i] = o->provenance[j];
        o->planes[2 * i] = o->planes[2 * j]; o->planes[2 * i + 1] = o->planes[2 * j + 1];
    }
    if (o->facade_likelihood[j] > o->facade_likelihood[i]) o->facade_likelihood[i] = o->facade_likelihood[j];
    A->x0 = ox + lo * ux + e * nx; A->y0 = oy + lo * uy + e * ny;
    A->x1 = ox + hi * ux + e * nx; A->y1 = oy + hi * uy + e * ny;
    return 1;
}

/* Merges near-collinear overlapping segments of [0, n) (see above) and compacts the set. */
static psimp_result psimp__seg_merge_all(psimp__seg_run *R, size_t n, double dist)
{
    psimp_segment_set *o = R->out;
    size_t i, j, w, tail = o->count - n;
    unsigned char *dead = PSIMP__CAST(unsigned char *, psimp__calloc_array(R->ctx, n ? n : 1, 1));
    if (!dead) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < n; ++i) if (o->provenance[i] < 0) dead[i] = 1;
    for (i = 0; i < n; ++i) {
        int again = 1, rounds = 0;
        if (dead[i]) continue;
        while (again && rounds++ < 64) {
            again = 0;
            for (j = i + 1; j < n; ++j)
                if (!dead[j] && psimp__seg_try_merge(R, i, j, dist)) {
                    dead[j] = 1;
                    again = 1;
                }
        }
    }
    for (i = 0, w = 0; i < o->count; ++i) {
        if (i < n && (dead[i] || o->provenance[i] < 0)) continue;
        o->segments[w] = o->segments[i]; o->provenance[w] = o->provenance[i];
        o->facade_likelihood[w] = o->facade_likelihood[i];
        o->planes[2 * w] = o->planes[2 * i]; o->planes[2 * w + 1] = o->planes[2 * i + 1];
        w++;
    }
    (void)tail;
    o->count = w;
    psimp__free(R->ctx, dead, n ? n : 1);
    return PSIMP_OK;
}

PSIMP_API psimp_segment_options psimp_segment_options_default(void)
{
    psimp_segment_options o;
    memset(&o, 0, sizeof o);
    return o;
}

PSIMP_API void psimp_segment_set_free(psimp_segment_set *s)
{
    if (!s) return;
    psimp__free(s->alloc_ctx, s->segments, s->count * sizeof(psimp_segment2));
    psimp__free(s->alloc_ctx, s->provenance, s->count * sizeof(int));
    psimp__free(s->alloc_ctx, s->facade_likelihood, s->count * sizeof(double));
    psimp__free(s->alloc_ctx, s->planes, s->count * 2 * sizeof(psimp_index));
    s->segments = NULL; s->provenance = NULL; s->facade_likelihood = NULL; s->planes = NULL;
    s->count = 0;
}

/* Scales from the options, else from the spacing recorded by the plane detection. */
static void psimp__seg_scales(psimp__seg_run *R)
{
    const psimp_segment_options *o = R->opt;
    double s = o->spacing > 0.0 ? o->spacing : R->pl->spacing, pa;
    if (!(s > 0.0) && R->cloud->count > 1) { /* planes made elsewhere: 2.5D guess from the xy box */
        double b[4] = {1e300, 1e300, -1e300, -1e300};
        size_t i;
        for (i = 0; i < R->cloud->count; ++i) {
            double x = R->cloud->xyz[3 * i], y = R->cloud->xyz[3 * i + 1];
            if (x < b[0]) b[0] = x;
            if (y < b[1]) b[1] = y;
            if (x > b[2]) b[2] = x;
            if (y > b[3]) b[3] = y;
        }
        s = sqrt((b[2] - b[0]) * (b[3] - b[1]) / (double)R->cloud->count);
    }
    if (!(s > 0.0) || !psimp__isfinite(s)) s = 0.1;
    R->spacing = s;
    R->tau = o->support_distance > 0.0 ? o->support_distance : 3.0 * s;
    R->gap = o->gap > 0.0 ? o->gap : 4.0 * s;
    R->minlen = o->min_length > 0.0 ? o->min_length : 4.0 * s;
    pa = o->parallel_angle > 0.0 ? o->parallel_angle : 8.0;
    R->par_cos = cos(pa * 3.14159265358979323846 / 180.0);
    R->cell = o->boundary_cell > 0.0 ? o->boundary_cell : 1.5 * s;
    R->tol = o->boundary_tolerance > 0.0 ? o->boundary_tolerance : 2.0 * R->cell;
    R->step = o->step_height > 0.0 ? o->step_height : 1.0;
    R->band = 2.0 * R->cell > 3.0 * s ? 2.0 * R->cell : 3.0 * s;
    R->min_outline = o->min_outline_points ? o->min_outline_points : 32;
    R->link = 4.0 * s > 1.0 ? 4.0 * s : 1.0;
    R->cut = 5.0 > 12.0 * s ? 5.0 : 12.0 * s;
    R->snap = (o->snap_angle > 0.0 ? o->snap_angle : 8.0) * 3.14159265358979323846 / 180.0;
}

/* Points of each region (counting sort by label), region boxes, the reference point. */
static psimp_result psimp__seg_regions(psimp__seg_run *R)
{
    const psimp_planes *P = R->pl;
    const double *xyz = R->cloud->xyz;
    size_t n = R->cloud->count, np = P->plane_count, i, assigned = 0;
    for (i = 0; i < 3 * n; ++i) if (!psimp__isfinite(xyz[i])) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < n; ++i) { R->ref[0] += xyz[3 * i]; R->ref[1] += xyz[3 * i + 1]; R->ref[2] += xyz[3 * i + 2]; }
    for (i = 0; i < 3 && n; ++i) R->ref[i] /= (double)n;
    R->rstart = PSIMP__CAST(psimp_index *, psimp__calloc_array(R->ctx, np + 1, sizeof(psimp_index)));
    R->rbox = PSIMP__CAST(double *, psimp__alloc_array(R->ctx, np + 1, 4 * sizeof(double)));
    if (!R->rstart || !R->rbox) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < np; ++i) { R->rbox[4 * i] = R->rbox[4 * i + 1] = 1e300; R->rbox[4 * i + 2] = R->rbox[4 * i + 3] = -1e300; }
    for (i = 0; i < n; ++i) {
        int32_t l = P->labels[i];
        double x = xyz[3 * i] - R->ref[0], y = xyz[3 * i + 1] - R->ref[1];
        double *b;
        if (l < 0) continue;
        if ((size_t)l >= np) return PSIMP_ERR_INVALID_ARGUMENT;
        R->rstart[l + 1]++;
        assigned++;
        b = R->rbox + 4 * (size_t)l;
        if (x < b[0]) b[0] = x;
        if (y < b[1]) b[1] = y;
        if (x > b[2]) b[2] = x;
        if (y > b[3]) b[3] = y;
    }
    for (i = 0; i < np; ++i) R->rstart[i + 1] += R->rstart[i];
    R->rpts = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, assigned ? assigned : 1, sizeof(psimp_index)));
    if (!R->rpts) return PSIMP_ERR_OUT_OF_MEMORY;
    R->nrpts = assigned ? assigned : 1;
    for (i = 0; i < n; ++i) if (P->labels[i] >= 0) R->rpts[R->rstart[P->labels[i]]++] = (psimp_index)i;
    for (i = np; i > 0; --i) R->rstart[i] = R->rstart[i - 1];
    R->rstart[0] = 0;
    return PSIMP_OK;
}

static int psimp__seg_progress(const psimp__seg_run *R, double f)
{
    return R->opt->progress && R->opt->progress(R->opt->progress_user, "segments", f) != 0;
}

/* Intersections, facades, outlines, footprints, in that order. */
static psimp_result psimp__seg_all(psimp__seg_run *R)
{
    const psimp_planes *P = R->pl;
    size_t i, np = P->plane_count, steps = P->adjacency_count + 2 * np + 1, done = 0;
    double box[4] = {1e300, 1e300, -1e300, -1e300};
    psimp__seg_loop L;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < R->cloud->count; ++i) {
        double x = R->cloud->xyz[3 * i] - R->ref[0], y = R->cloud->xyz[3 * i + 1] - R->ref[1];
        if (x < box[0]) box[0] = x;
        if (y < box[1]) box[1] = y;
        if (x > box[2]) box[2] = x;
        if (y > box[3]) box[3] = y;
    }
    r = psimp__seg_grid_build(R, &R->all, NULL, R->cloud->count, box, 4.0 * R->spacing > 1.0 ? 4.0 * R->spacing : 1.0);
    for (i = 0; r == PSIMP_OK && i < P->adjacency_count; ++i, ++done) {
        if ((done & 255u) == 0 && psimp__seg_progress(R, (double)done / (double)steps)) return PSIMP_ERR_CANCELLED;
        if (P->adjacency[2 * i] >= np || P->adjacency[2 * i + 1] >= np) return PSIMP_ERR_INVALID_ARGUMENT;
        r = psimp__seg_pair(R, P->adjacency[2 * i], P->adjacency[2 * i + 1]);
    }
    for (i = 0; r == PSIMP_OK && i < np; ++i, ++done)
        if (P->planes[i].kind == PSIMP_PLANE_VERTICAL) r = psimp__seg_facade(R, (psimp_index)i);
    memset(&L, 0, sizeof L);
    for (i = 0; r == PSIMP_OK && !R->opt->no_boundaries && i < np; ++i, ++done) {
        if ((done & 15u) == 0 && psimp__seg_progress(R, (double)done / (double)steps)) { r = PSIMP_ERR_CANCELLED; break; }
        if (P->planes[i].kind != PSIMP_PLANE_VERTICAL) r = psimp__seg_outline(R, (psimp_index)i, &L);
    }
    psimp__seg_loop_free(R->ctx, &L);
    if (r == PSIMP_OK && !R->opt->no_regularize && R->out->count <= PSIMP__SEG_REG_MAX) {
        size_t n = R->out->count;
        double md = R->spacing < 0.1 ? 0.1 : R->spacing > 0.3 ? 0.3 : R->spacing;
        r = psimp__seg_regularize(R, n, R->link, R->snap);
        if (r == PSIMP_OK) r = psimp__seg_merge_all(R, n, md);
    }
    for (i = 0; r == PSIMP_OK && i < R->opt->footprint_count; ++i) {
        const psimp_segment2 *f = &R->opt->footprints[i];
        r = psimp__seg_push(R, f->x0 - R->ref[0], f->y0 - R->ref[1], f->x1 - R->ref[0], f->y1 - R->ref[1],
                            PSIMP_SEGMENT_FOOTPRINT, 1.0, PSIMP_NONE, PSIMP_NONE);
    }
    if (r == PSIMP_OK && psimp__seg_progress(R, 1.0)) r = PSIMP_ERR_CANCELLED;
    return r;
}

/* Shrinks an output array from `cap` to `count` elements so the free sizes are exact. */
static psimp_result psimp__seg_shrink(void *ctx, void **p, size_t cap, size_t count, size_t elem)
{
    void *q;
    if (cap == count || !*p) return PSIMP_OK;
    if (count == 0) { psimp__free(ctx, *p, cap * elem); *p = NULL; return PSIMP_OK; }
    q = psimp__realloc(ctx, *p, cap * elem, count * elem);
    if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
    *p = q;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_segments_extract(const psimp_pointcloud *cloud, const psimp_planes *planes,
                                              const psimp_segment_options *opt, psimp_segment_set *out)
{
    psimp_segment_options defaults = psimp_segment_options_default();
    psimp__seg_run R;
    psimp_result r;
    size_t n;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    if (!opt) opt = &defaults;
    out->alloc_ctx = opt->alloc_ctx;
    if (!cloud || !planes || (cloud->count && !cloud->xyz) || planes->point_count != cloud->count ||
        (cloud->count && !planes->labels) || (planes->plane_count && !planes->planes) ||
        (planes->adjacency_count && !planes->adjacency) || (opt->footprint_count && !opt->footprints) ||
        opt->support_distance < 0.0 || opt->gap < 0.0 || opt->min_length < 0.0 || opt->spacing < 0.0)
        return PSIMP_ERR_INVALID_ARGUMENT;
    if (cloud->count >= (size_t)PSIMP_NONE || planes->plane_count >= (size_t)INT32_MAX) return PSIMP_ERR_TOO_LARGE;
    memset(&R, 0, sizeof R);
    R.cloud = cloud; R.pl = planes; R.opt = opt; R.ctx = opt->alloc_ctx; R.out = out;
    psimp__seg_scales(&R);
    r = psimp__seg_regions(&R);
    if (r == PSIMP_OK) r = psimp__seg_all(&R);
    n = out->count;
    if (r == PSIMP_OK) r = psimp__seg_shrink(R.ctx, (void **)(void *)&out->segments, R.cap[0], n, sizeof(psimp_segment2));
    if (r == PSIMP_OK) R.cap[0] = n;
    if (r == PSIMP_OK) r = psimp__seg_shrink(R.ctx, (void **)(void *)&out->provenance, R.cap[1], n, sizeof(int));
    if (r == PSIMP_OK) R.cap[1] = n;
    if (r == PSIMP_OK) r = psimp__seg_shrink(R.ctx, (void **)(void *)&out->facade_likelihood, R.cap[2], n, sizeof(double));
    if (r == PSIMP_OK) R.cap[2] = n;
    if (r == PSIMP_OK) r = psimp__seg_shrink(R.ctx, (void **)(void *)&out->planes, R.cap[3], 2 * n, sizeof(psimp_index));
    if (r == PSIMP_OK) R.cap[3] = 2 * n;
    psimp__free(R.ctx, R.rstart, (planes->plane_count + 1) * sizeof(psimp_index));
    psimp__free(R.ctx, R.rbox, (planes->plane_count + 1) * 4 * sizeof(double));
    psimp__free(R.ctx, R.rpts, R.nrpts * sizeof(psimp_index));
    psimp__seg_grid_free(R.ctx, &R.all);
    psimp__free(R.ctx, R.buf, R.buf_cap * sizeof(double));
    psimp__free(R.ctx, R.flags, R.flags_cap);
    if (r != PSIMP_OK) { /* free with the capacities actually held */
        psimp__free(R.ctx, out->segments, R.cap[0] * sizeof(psimp_segment2));
        psimp__free(R.ctx, out->provenance, R.cap[1] * sizeof(int));
        psimp__free(R.ctx, out->facade_likelihood, R.cap[2] * sizeof(double));
        psimp__free(R.ctx, out->planes, R.cap[3] * sizeof(psimp_index));
        memset(out, 0, sizeof *out);
        out->alloc_ctx = opt->alloc_ctx;
    }
    return r;
}

/* =========================================================================
 * >>graphcut   Max-flow and alpha-expansion (paper section 7, [BVZ01])     [impl]
 * ========================================================================= */
/* Max-flow: Boykov-Kolmogorov (PAMI 2004) after Kolmogorov's maxflow 3: a source tree and a
 * sink tree grown from active nodes in FIFO order, augmentation where they touch, adoption of
 * orphans (timestamps cache the checks of a chain to its terminal); one greedy pass first
 * saturates the paths s -> i -> j -> t. Two changes measured on expansion graphs: an orphan
 * takes the first neighbour that still reaches the terminal rather than the nearest, and the
 * growth does not re-hang nodes on shorter paths. The scans of growth and adoption test 16 arcs
 * at a time without branches (the tests are unpredictable; mispredictions were most of the
 * time). Flat arrays: arcs sorted by tail (node i's arcs are [first[i], first[i+1])), head,
 * sister and residual apart, so that the networks of an expansion share one topology; between
 * solves a network keeps only its parent arcs, sides and residuals (the rest of the state is
 * one array for all). No recursion; the orphan list needs <= node_count slots per phase.
 * Expansion of alpha: x_i = 1 (sink side) means "switch to alpha"; the network holds every node
 * that may take alpha (those that have it are isolated: weight 0, arcs 0), neighbours outside
 * it are constants. When every node may take alpha the network is the graph itself: its
 * topology is built once and shared by those labels. Ties go to "keep": only nodes that still
 * reach the sink switch. The gain of a move is recomputed from the true costs and the move kept
 * only if it lowers the energy beyond rounding. When memory allows, each label keeps its network
 * between its moves and only the terms of changed nodes are updated in the residual network,
 * reusing flow and search trees (Kohli-Torr dynamic cuts, the "recycle" of Alahari-Kohli-Torr):
 * the later cycles, where few labels change, then cost a fraction of a fresh max-flow; when 40%
 * of the nodes changed, a fresh network is cheaper. Each move stays exactly optimal. */

#define PSIMP__MF_TERMINAL ((psimp_index)0xFFFFFFFEu)
#define PSIMP__MF_ORPHAN ((psimp_index)0xFFFFFFFDu)
#define PSIMP__MF_MAX_NODES ((size_t)0xFFFFFFFCu)
#define PSIMP__MF_MAX_ARCS ((size_t)0xFFFFFFFCu)
#define PSIMP__MF_CLOCK_MAX ((psimp_index)0xFFFFFF00u)

/* The state of a node during a solve (the expansion shares one array between its networks: only
 * the parent arc and the tree side are kept between solves; every solve ends with no active node
 * and `ts` below the clock, which only grows). */
struct psimp__maxflow_node {
    psimp_index next_active; /* NONE: not active; itself: last of the queue */
    psimp_index ts;          /* time of the last distance check */
    psimp_index dist;        /* distance to the terminal, valid when ts is recent */
};

/* State of one solve over a network's arrays. */
typedef struct psimp__mf_run {
    psimp_index *parent;     /* arc to the parent, PSIMP__MF_TERMINAL, PSIMP__MF_ORPHAN, or NONE (free) */
    struct psimp__maxflow_node *nodes;
    unsigned char *sink;     /* tree of a node when its parent != NONE: 1 = sink */
    double *tr;              /* > 0: residual s -> node; < 0: residual node -> t */
    double *rcap;            /* residual of each arc */
    const psimp_index *first, *head, *sister;
    psimp_index *orphans;
    size_t orphan_head, orphan_tail;
    psimp_index queue_first, queue_last;
    psimp_index time;        /* the clock: only grows, restarted before it wraps */
    size_t state_count;      /* entries of `nodes` (the clock restart clears them all) */
    double flow;
} psimp__mf_run;

/* Advances the clock; before it wraps, clears every timestamp and starts again (timestamps only
 * matter within one adoption phase, and there is none in progress here). */
static void psimp__mf_tick(psimp__mf_run *run)
{
    size_t k;
    if (++run->time < PSIMP__MF_CLOCK_MAX) return;
    for (k = 0; k < run->state_count; ++k) run->nodes[k].ts = 0;
    run->time = 1;
}

static void psimp__mf_set_active(psimp__mf_run *run, psimp_index i)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    if (nodes[i].next_active != PSIMP_NONE) return;
    if (run->queue_last != PSIMP_NONE) nodes[run->queue_last].next_active = i;
    else run->queue_first = i;
    run->queue_last = i;
    nodes[i].next_active = i;
}

/* Pops the next active node that is still in a tree, or NONE. */
static psimp_index psimp__mf_next_active(psimp__mf_run *run)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    psimp_index *parent = run->parent;
    psimp_index i;
    for (;;) {
        i = run->queue_first;
        if (i == PSIMP_NONE) return PSIMP_NONE;
        if (nodes[i].next_active == i) run->queue_first = run->queue_last = PSIMP_NONE;
        else run->queue_first = nodes[i].next_active;
        nodes[i].next_active = PSIMP_NONE;
        if (parent[i] != PSIMP_NONE) return i;
    }
}

static void psimp__mf_set_orphan(psimp__mf_run *run, psimp_index i)
{
    run->parent[i] = PSIMP__MF_ORPHAN;
    run->orphans[run->orphan_tail++] = i;
}

static void psimp__mf_augment(psimp__mf_run *run, psimp_index middle)
{
    const psimp_index *parent = run->parent;
    const psimp_index *head = run->head, *sister = run->sister;
    double *rcap = run->rcap, *tr = run->tr;
    psimp_index i, a, ms = sister[middle];
    double b = rcap[middle];
    for (i = head[ms];; i = head[a]) { /* source tree: bottleneck */
        a = parent[i];
        if (a == PSIMP__MF_TERMINAL) break;
        if (b > rcap[sister[a]]) b = rcap[sister[a]];
    }
    if (b > tr[i]) b = tr[i];
    for (i = head[middle];; i = head[a]) { /* sink tree */
        a = parent[i];
        if (a == PSIMP__MF_TERMINAL) break;
        if (b > rcap[a]) b = rcap[a];
    }
    if (b > -tr[i]) b = -tr[i];

    rcap[ms] += b;
    rcap[middle] -= b;
    for (i = head[ms];; i = head[a]) {
        psimp_index s;
        a = parent[i];
        if (a == PSIMP__MF_TERMINAL) break;
        s = sister[a];
        rcap[a] += b;
        rcap[s] -= b;
        if (rcap[s] <= 0.0) { rcap[s] = 0.0; psimp__mf_set_orphan(run, i); }
    }
    tr[i] -= b;
    if (tr[i] <= 0.0) { tr[i] = 0.0; psimp__mf_set_orphan(run, i); }
    for (i = head[middle];; i = head[a]) {
        a = parent[i];
        if (a == PSIMP__MF_TERMINAL) break;
        rcap[sister[a]] += b;
        rcap[a] -= b;
        if (rcap[a] <= 0.0) { rcap[a] = 0.0; psimp__mf_set_orphan(run, i); }
    }
    tr[i] += b;
    if (tr[i] >= 0.0) { tr[i] = 0.0; psimp__mf_set_orphan(run, i); }
    run->flow += b;
}

/* Distance from the head of a0 to its terminal through valid parents, or PSIMP_NONE when the
 * chain meets an orphan; marks the chain with the current time. */
static psimp_index psimp__mf_origin(psimp__mf_run *run, psimp_index a0)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    psimp_index *parent = run->parent;
    const psimp_index *head = run->head;
    psimp_index j = head[a0], a, d = 0;
    for (;;) {
        if (nodes[j].ts == run->time) { d += nodes[j].dist; break; }
        a = parent[j];
        d++;
        if (a == PSIMP__MF_TERMINAL) { nodes[j].ts = run->time; nodes[j].dist = 1; break; }
        if (a == PSIMP__MF_ORPHAN) return PSIMP_NONE;
        j = head[a];
    }
    for (j = head[a0]; nodes[j].ts != run->time; j = head[parent[j]]) {
        nodes[j].ts = run->time;
        nodes[j].dist = d--;
    }
    return nodes[head[a0]].dist;
}

/* Finds a new parent for orphan i in its own tree, or frees it (and orphans its children). */
static void psimp__mf_adopt(psimp__mf_run *run, psimp_index i)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    psimp_index *parent = run->parent;
    const unsigned char *sk = run->sink;
    const psimp_index *head = run->head, *sister = run->sister;
    const double *rcap = run->rcap;
    int sink = sk[i];
    psimp_index a0, d, d_min = PSIMP_NONE, a0_min = PSIMP_NONE, first = run->first[i], end = run->first[i + 1], buf[16], buf2[16];
    size_t cnt, cnt2, k;
    for (a0 = first; a0 < end && a0_min == PSIMP_NONE;) { /* the first neighbour in the tree that still roots */
        psimp_index stop = end - a0 > 16 ? a0 + 16 : end;
        for (cnt = 0; a0 < stop; ++a0) {
            psimp_index j = head[a0], p = parent[j];
            buf[cnt] = a0;
            cnt += (size_t)(((sink ? rcap[a0] : rcap[sister[a0]]) > 0.0) & (p != PSIMP_NONE) & (sk[j] == sink));
        }
        for (k = 0; k < cnt; ++k) {
            d = psimp__mf_origin(run, buf[k]);
            if (d != PSIMP_NONE) { a0_min = buf[k]; d_min = d; break; }
        }
    }
    parent[i] = a0_min;
    if (a0_min != PSIMP_NONE) {
        nodes[i].ts = run->time;
        nodes[i].dist = d_min + 1;
        return;
    }
    for (a0 = first; a0 < end;) { /* freed: its neighbours in the tree become active, its children orphans */
        psimp_index stop = end - a0 > 16 ? a0 + 16 : end;
        for (cnt = cnt2 = 0; a0 < stop; ++a0) {
            psimp_index j = head[a0], p = parent[j];
            int same = (p != PSIMP_NONE) & (sk[j] == sink);
            buf[cnt] = j;
            cnt += (size_t)(same & ((sink ? rcap[a0] : rcap[sister[a0]]) > 0.0));
            buf2[cnt2] = j;
            cnt2 += (size_t)(same & (p != PSIMP__MF_TERMINAL) & (p != PSIMP__MF_ORPHAN));
        }
        for (k = 0; k < cnt; ++k) psimp__mf_set_active(run, buf[k]);
        for (k = 0; k < cnt2; ++k) { /* parent read again: a parallel arc may have orphaned it already */
            psimp_index j = buf2[k], p = parent[j];
            if (p != PSIMP__MF_TERMINAL && p != PSIMP__MF_ORPHAN && head[p] == i) psimp__mf_set_orphan(run, j);
        }
    }
}

/* Grows the tree of active node i by one layer; returns the arc from the source tree to the
 * sink tree when the trees meet, else PSIMP_NONE. */
static psimp_index psimp__mf_grow(psimp__mf_run *run, psimp_index i)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    psimp_index *parent = run->parent;
    unsigned char *sk = run->sink;
    const psimp_index *head = run->head, *sister = run->sister;
    const double *rcap = run->rcap;
    psimp_index a = run->first[i], end = run->first[i + 1], ts = nodes[i].ts, dist = nodes[i].dist, found = PSIMP_NONE;
    psimp_index grab[16];
    int sink = sk[i];
    while (a < end && found == PSIMP_NONE) { /* chunks: the tests are branch-free, the rare cases branch */
        psimp_index stop = end - a > 16 ? a + 16 : end;
        size_t cnt = 0, k;
        for (; a < stop; ++a) {
            psimp_index j = head[a], p = parent[j];
            int ok = (sink ? rcap[sister[a]] : rcap[a]) > 0.0;
            grab[cnt] = a;
            cnt += (size_t)(ok & (p == PSIMP_NONE));
            if (ok & (p != PSIMP_NONE) & (sk[j] != sink)) { found = sink ? sister[a] : a; break; }
        }
        for (k = 0; k < cnt; ++k) { /* free neighbours join the tree */
            psimp_index b = grab[k], j = head[b];
            sk[j] = (unsigned char)sink;
            parent[j] = sister[b];
            nodes[j].ts = ts;
            nodes[j].dist = dist + 1;
            psimp__mf_set_active(run, j);
        }
    }
    return found;
}

/* Saturates the paths s -> i -> j -> t of one arc before the trees are built: on expansion
 * graphs (every node has a terminal arc) this is much of the flow, at a fraction of the cost of
 * the tree machinery (no orphans). Exact: `d` is one of the three values, so one becomes 0. */
static double psimp__mf_greedy(psimp__mf_run *run, size_t n)
{
    const psimp_index *first = run->first, *head = run->head, *sister = run->sister;
    double *tr = run->tr, *rcap = run->rcap, flow = 0.0;
    size_t i;
    for (i = 0; i < n; ++i) {
        psimp_index a, end = first[i + 1];
        if (tr[i] <= 0.0) continue;
        for (a = first[i]; a < end; ++a) {
            psimp_index j = head[a];
            double d = tr[i];
            if (tr[j] >= 0.0 || rcap[a] <= 0.0) continue;
            if (d > rcap[a]) d = rcap[a];
            if (d > -tr[j]) d = -tr[j];
            tr[i] = d == tr[i] ? 0.0 : tr[i] - d;
            tr[j] = d == -tr[j] ? 0.0 : tr[j] + d;
            rcap[a] = d == rcap[a] ? 0.0 : rcap[a] - d;
            rcap[sister[a]] += d;
            flow += d;
            if (tr[i] <= 0.0) break;
        }
    }
    return flow;
}

/* The BK main loop: grow, augment, adopt until no node is active. */
static void psimp__mf_loop(psimp__mf_run *run)
{
    psimp_index i, a, current = PSIMP_NONE;
    for (;;) {
        i = current;
        if (i != PSIMP_NONE) {
            run->nodes[i].next_active = PSIMP_NONE;
            if (run->parent[i] == PSIMP_NONE) i = PSIMP_NONE;
        }
        if (i == PSIMP_NONE) {
            i = psimp__mf_next_active(run);
            if (i == PSIMP_NONE) break;
        }
        a = psimp__mf_grow(run, i);
        psimp__mf_tick(run);
        if (a == PSIMP_NONE) { current = PSIMP_NONE; continue; }
        run->nodes[i].next_active = i; /* keep i active without queueing it twice */
        current = i;
        psimp__mf_augment(run, a);
        while (run->orphan_head < run->orphan_tail) psimp__mf_adopt(run, run->orphans[run->orphan_head++]);
        run->orphan_head = run->orphan_tail = 0;
    }
}

static void psimp__mf_run_init(psimp__mf_run *run, psimp_index *parent, struct psimp__maxflow_node *nodes, size_t state_count,
                               unsigned char *sink, double *tr, double *rcap, const psimp_index *first,
                               const psimp_index *head, const psimp_index *sister, psimp_index *orphans, psimp_index time)
{
    run->state_count = state_count;
    run->parent = parent;
    run->nodes = nodes;
    run->sink = sink;
    run->tr = tr;
    run->rcap = rcap;
    run->first = first;
    run->head = head;
    run->sister = sister;
    run->orphans = orphans;
    run->orphan_head = run->orphan_tail = 0;
    run->queue_first = run->queue_last = PSIMP_NONE;
    run->time = time;
    run->flow = 0.0;
}

/* A maximum flow from scratch (the residuals as they are): greedy pass, trees, main loop. */
static void psimp__mf_solve_fresh(psimp__mf_run *run, size_t n)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    psimp_index *parent = run->parent;
    size_t k;
    run->flow += psimp__mf_greedy(run, n);
    for (k = 0; k < n; ++k) {
        struct psimp__maxflow_node *nd = &nodes[k];
        nd->next_active = PSIMP_NONE;
        nd->ts = 0;
        nd->dist = 1;
        parent[k] = PSIMP_NONE;
        run->sink[k] = (unsigned char)(run->tr[k] < 0.0); /* defined for free nodes too: read without branches */
        if (run->tr[k] != 0.0) {
            parent[k] = PSIMP__MF_TERMINAL;
            psimp__mf_set_active(run, (psimp_index)k);
        }
    }
    psimp__mf_loop(run);
}

/* Re-roots the nodes whose residuals changed (marked[0..count), flagged in mark[], cleared
 * here) as in Kolmogorov's maxflow 3 (reuse_trees), then the main loop: the flow and the search
 * trees of the last solve are kept (Kohli and Torr's dynamic graph cuts). */
static void psimp__mf_solve_marked(psimp__mf_run *run, const psimp_index *marked, size_t count, unsigned char *mark)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    psimp_index *parent = run->parent;
    unsigned char *sk = run->sink;
    const psimp_index *head = run->head, *sister = run->sister;
    const double *rcap = run->rcap;
    size_t k;
    psimp__mf_tick(run);
    for (k = 0; k < count; ++k) {
        psimp_index i = marked[k], a, end = run->first[i + 1];
        int sink;
        mark[i] = 0;
        psimp__mf_set_active(run, i);
        if (run->tr[i] == 0.0) {
            if (parent[i] != PSIMP_NONE && parent[i] != PSIMP__MF_ORPHAN) psimp__mf_set_orphan(run, i);
            continue;
        }
        sink = run->tr[i] < 0.0;
        if (parent[i] == PSIMP_NONE || parent[i] == PSIMP__MF_ORPHAN || sk[i] != sink) {
            sk[i] = (unsigned char)sink;
            for (a = run->first[i]; a < end; ++a) {
                psimp_index j = head[a];
                if (mark[j]) continue;
                if (parent[j] == sister[a]) psimp__mf_set_orphan(run, j);
                if (parent[j] != PSIMP_NONE && sk[j] != sink && (sink ? rcap[sister[a]] : rcap[a]) > 0.0)
                    psimp__mf_set_active(run, j);
            }
        }
        parent[i] = PSIMP__MF_TERMINAL;
        nodes[i].ts = run->time;
        nodes[i].dist = 1;
    }
    while (run->orphan_head < run->orphan_tail) {
        psimp_index i = run->orphans[run->orphan_head++];
        if (parent[i] == PSIMP__MF_ORPHAN) psimp__mf_adopt(run, i);
    }
    run->orphan_head = run->orphan_tail = 0;
    psimp__mf_loop(run);
}

/* ---- the public network ---- */

static void psimp__maxflow_free_arrays(psimp_maxflow *mf)
{
    void *c = mf->alloc_ctx;
    size_t nc = mf->node_capacity, ac = mf->arc_capacity;
    psimp__free(c, mf->parent, nc * sizeof(psimp_index));
    psimp__free(c, mf->nodes, nc * sizeof(*mf->nodes));
    psimp__free(c, mf->sink, nc);
    psimp__free(c, mf->tr, nc * sizeof(double));
    psimp__free(c, mf->first, (nc + 1) * sizeof(psimp_index));
    psimp__free(c, mf->orphans, nc * sizeof(psimp_index));
    psimp__free(c, mf->marked, nc * sizeof(psimp_index));
    psimp__free(c, mf->mark, nc);
    psimp__free(c, mf->head, ac * sizeof(psimp_index));
    psimp__free(c, mf->sister, ac * sizeof(psimp_index));
    psimp__free(c, mf->rcap, ac * sizeof(double));
    psimp__free(c, mf->head_b, ac * sizeof(psimp_index));
    psimp__free(c, mf->sister_b, ac * sizeof(psimp_index));
    psimp__free(c, mf->rcap_b, ac * sizeof(double));
    psimp__free(c, mf->arc_pos, ac * sizeof(psimp_index));
}

/* Room for `nodes` nodes and `arcs` arcs: all arrays are replaced together or not at all. */
static psimp_result psimp__maxflow_reserve(psimp_maxflow *mf, size_t nodes, size_t arcs)
{
    psimp_maxflow t = *mf;
    void *c = mf->alloc_ctx;
    size_t n = mf->node_count, m = mf->arc_count;
    if (nodes > PSIMP__MF_MAX_NODES || arcs > PSIMP__MF_MAX_ARCS) return PSIMP_ERR_TOO_LARGE;
    if (nodes <= mf->node_capacity && arcs <= mf->arc_capacity && mf->first) return PSIMP_OK;
    t.node_capacity = nodes > mf->node_capacity ? (nodes > 2 * mf->node_capacity ? nodes : 2 * mf->node_capacity) : mf->node_capacity;
    t.arc_capacity = arcs > mf->arc_capacity ? (arcs > 2 * mf->arc_capacity ? arcs : 2 * mf->arc_capacity) : mf->arc_capacity;
    if (t.node_capacity > PSIMP__MF_MAX_NODES) t.node_capacity = nodes;
    if (t.arc_capacity > PSIMP__MF_MAX_ARCS) t.arc_capacity = arcs;
    t.parent = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.node_capacity, sizeof(psimp_index)));
    t.nodes = PSIMP__CAST(struct psimp__maxflow_node *, psimp__alloc_array(c, t.node_capacity, sizeof(*t.nodes)));
    t.sink = PSIMP__CAST(unsigned char *, psimp__alloc_array(c, t.node_capacity, 1));
    t.tr = PSIMP__CAST(double *, psimp__alloc_array(c, t.node_capacity, sizeof(double)));
    t.first = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.node_capacity + 1, sizeof(psimp_index)));
    t.orphans = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.node_capacity, sizeof(psimp_index)));
    t.marked = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.node_capacity, sizeof(psimp_index)));
    t.mark = PSIMP__CAST(unsigned char *, psimp__calloc_array(c, t.node_capacity, 1));
    t.head = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.arc_capacity, sizeof(psimp_index)));
    t.sister = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.arc_capacity, sizeof(psimp_index)));
    t.rcap = PSIMP__CAST(double *, psimp__alloc_array(c, t.arc_capacity, sizeof(double)));
    t.head_b = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.arc_capacity, sizeof(psimp_index)));
    t.sister_b = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.arc_capacity, sizeof(psimp_index)));
    t.rcap_b = PSIMP__CAST(double *, psimp__alloc_array(c, t.arc_capacity, sizeof(double)));
    t.arc_pos = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.arc_capacity, sizeof(psimp_index)));
    if (!t.first || (t.node_capacity && (!t.parent || !t.nodes || !t.sink || !t.tr || !t.orphans || !t.marked || !t.mark)) ||
        (t.arc_capacity && (!t.head || !t.sister || !t.rcap || !t.head_b || !t.sister_b || !t.rcap_b || !t.arc_pos))) {
        psimp__maxflow_free_arrays(&t);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (n) {
        memcpy(t.parent, mf->parent, n * sizeof(psimp_index));
        memcpy(t.nodes, mf->nodes, n * sizeof(*t.nodes));
        memcpy(t.sink, mf->sink, n);
        memcpy(t.tr, mf->tr, n * sizeof(double));
        memcpy(t.first, mf->first, (n + 1) * sizeof(psimp_index));
        memcpy(t.mark, mf->mark, n);
    }
    if (mf->marked_count) memcpy(t.marked, mf->marked, mf->marked_count * sizeof(psimp_index));
    if (m) {
        memcpy(t.head, mf->head, m * sizeof(psimp_index));
        memcpy(t.sister, mf->sister, m * sizeof(psimp_index));
        memcpy(t.rcap, mf->rcap, m * sizeof(double));
    }
    psimp__maxflow_free_arrays(mf);
    *mf = t;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_maxflow_init(psimp_maxflow *mf, size_t node_hint, size_t edge_hint, void *alloc_ctx)
{
    psimp_result r;
    size_t arcs;
    if (!mf) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(mf, 0, sizeof(*mf));
    mf->alloc_ctx = alloc_ctx;
    if (!psimp__size_mul(edge_hint, 2, &arcs)) return PSIMP_ERR_TOO_LARGE;
    r = psimp__maxflow_reserve(mf, node_hint, arcs);
    if (r != PSIMP_OK) psimp_maxflow_free(mf);
    return r;
}

PSIMP_API void psimp_maxflow_free(psimp_maxflow *mf)
{
    void *ctx;
    if (!mf) return;
    ctx = mf->alloc_ctx;
    psimp__maxflow_free_arrays(mf);
    memset(mf, 0, sizeof(*mf));
    mf->alloc_ctx = ctx;
}

PSIMP_API void psimp_maxflow_clear(psimp_maxflow *mf)
{
    if (!mf) return;
    for (; mf->marked_count > 0; --mf->marked_count) mf->mark[mf->marked[mf->marked_count - 1]] = 0;
    mf->node_count = 0;
    mf->arc_count = 0;
    mf->flow = 0.0;
    mf->solved = 0;
    mf->compact = 0;
}

PSIMP_API psimp_result psimp_maxflow_add_node(psimp_maxflow *mf, size_t count, psimp_index *out_first)
{
    psimp_result r;
    size_t i, need;
    if (!mf) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!psimp__size_add(mf->node_count, count, &need)) return PSIMP_ERR_TOO_LARGE;
    r = psimp__maxflow_reserve(mf, need, mf->arc_count);
    if (r != PSIMP_OK) return r;
    for (i = mf->node_count; i < need; ++i) {
        mf->parent[i] = PSIMP_NONE;
        mf->nodes[i].next_active = PSIMP_NONE;
        mf->nodes[i].ts = 0;
        mf->nodes[i].dist = 0;
        mf->sink[i] = 0;
        mf->tr[i] = 0.0;
    }
    if (out_first) *out_first = (psimp_index)mf->node_count;
    mf->node_count = need;
    mf->solved = 0;
    mf->compact = 0;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_maxflow_add_edge(psimp_maxflow *mf, psimp_index u, psimp_index v, double cap, double rev_cap)
{
    psimp_result r;
    size_t a;
    if (!mf || u >= mf->node_count || v >= mf->node_count) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!psimp__isfinite(cap) || !psimp__isfinite(rev_cap)) return PSIMP_ERR_NONFINITE;
    if (cap < 0.0 || rev_cap < 0.0) return PSIMP_ERR_INVALID_ARGUMENT;
    if (u == v) return PSIMP_OK;
    if (mf->arc_count + 2 > mf->arc_capacity) {
        r = psimp__maxflow_reserve(mf, mf->node_count, mf->arc_count + 2);
        if (r != PSIMP_OK) return r;
    }
    a = mf->arc_count;
    mf->head[a] = v;
    mf->sister[a] = (psimp_index)(a + 1);
    mf->rcap[a] = cap;
    mf->head[a + 1] = u;
    mf->sister[a + 1] = (psimp_index)a;
    mf->rcap[a + 1] = rev_cap;
    mf->arc_count += 2;
    mf->compact = 0;
    mf->solved = 0;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_maxflow_add_tweights(psimp_maxflow *mf, psimp_index u, double cap_source, double cap_sink)
{
    double delta;
    if (!mf || u >= mf->node_count) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!psimp__isfinite(cap_source) || !psimp__isfinite(cap_sink)) return PSIMP_ERR_NONFINITE;
    delta = mf->tr[u];
    if (delta > 0.0) cap_source += delta;
    else cap_sink -= delta;
    mf->flow += cap_source < cap_sink ? cap_source : cap_sink;
    mf->tr[u] = cap_source - cap_sink;
    mf->solved = 0;
    return PSIMP_OK;
}

/* Sorts the arcs by tail (stable) into the other buffers, fixing sisters: node i's arcs become
 * [first[i], first[i + 1]); arc_pos keeps where each arc went. Uses `dist` as a cursor (reset by
 * the solve). */
static void psimp__mf_compact(psimp_maxflow *mf)
{
    struct psimp__maxflow_node *nodes = mf->nodes;
    psimp_index *first = mf->first, *head = mf->head, *sister = mf->sister, *pos = mf->arc_pos, *t;
    double *rcap = mf->rcap, *tc;
    size_t i, n = mf->node_count, m = mf->arc_count;
    for (i = 0; i <= n; ++i) first[i] = 0;
    for (i = 0; i < m; ++i) first[head[sister[i]] + 1]++;
    for (i = 0; i < n; ++i) { first[i + 1] += first[i]; nodes[i].dist = first[i]; }
    for (i = 0; i < m; ++i) pos[i] = nodes[head[sister[i]]].dist++;
    for (i = 0; i < m; ++i) {
        mf->head_b[pos[i]] = head[i];
        mf->sister_b[pos[i]] = pos[sister[i]];
        mf->rcap_b[pos[i]] = rcap[i];
    }
    t = mf->head; mf->head = mf->head_b; mf->head_b = t;
    t = mf->sister; mf->sister = mf->sister_b; mf->sister_b = t;
    tc = mf->rcap; mf->rcap = mf->rcap_b; mf->rcap_b = tc;
    mf->compact = 1;
}

PSIMP_API psimp_result psimp_maxflow_solve(psimp_maxflow *mf, double *out_flow)
{
    psimp__mf_run run;
    if (out_flow) *out_flow = 0.0;
    if (!mf) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!mf->first) { mf->solved = 1; if (out_flow) *out_flow = mf->flow; return PSIMP_OK; }
    if (!mf->compact) psimp__mf_compact(mf);
    psimp__mf_run_init(&run, mf->parent, mf->nodes, mf->node_count, mf->sink, mf->tr, mf->rcap, mf->first, mf->head, mf->sister,
                       mf->orphans, 0);
    run.flow = mf->flow;
    psimp__mf_solve_fresh(&run, mf->node_count);
    for (; mf->marked_count > 0; --mf->marked_count) mf->mark[mf->marked[mf->marked_count - 1]] = 0;
    mf->flow = run.flow;
    mf->time = run.time;
    mf->solved = 1;
    if (out_flow) *out_flow = mf->flow;
    return PSIMP_OK;
}

PSIMP_API int psimp_maxflow_is_source_side(const psimp_maxflow *mf, psimp_index u)
{
    if (!mf || u >= mf->node_count) return 1;
    return !(mf->parent[u] != PSIMP_NONE && mf->sink[u]);
}

/* ---- incremental changes of a solved network (search trees and flow reused, as in Kohli and
 * Torr's dynamic graph cuts): change residuals, mark the nodes, solve again. The expansion
 * uses these on its own networks; the public network has them privately (tests). ---- */
typedef struct psimp__mf_marks {
    psimp_index *list;   /* nodes whose residuals changed since the last solve */
    unsigned char *flag; /* flag[i]: i is in list */
    size_t count;
} psimp__mf_marks;

static void psimp__mf_mark(psimp__mf_marks *mk, psimp_index i)
{
    if (mk->flag[i]) return;
    mk->flag[i] = 1;
    mk->list[mk->count++] = i;
}

/* Adds delta to the capacity of arc a. When the flow on it exceeds the new capacity, the
 * excess goes through the terminals of its two ends (a constant change of every cut). */
static void psimp__mf_add_cap(double *rcap, double *tr, const psimp_index *head, const psimp_index *sister,
                              psimp__mf_marks *mk, psimp_index a, double delta)
{
    psimp_index sis = sister[a], i = head[sis], j = head[a];
    double r = rcap[a] + delta;
    if (r < 0.0) {
        rcap[a] = 0.0;
        rcap[sis] += r;
        if (rcap[sis] < 0.0) rcap[sis] = 0.0; /* rounding */
        tr[i] -= r;
        tr[j] += r;
    } else {
        rcap[a] = r;
    }
    psimp__mf_mark(mk, i);
    psimp__mf_mark(mk, j);
}

PSIMP__MAYBE_UNUSED static void psimp__mf_change_tr(psimp_maxflow *mf, psimp_index i, double delta)
{
    psimp__mf_marks mk;
    mk.list = mf->marked; mk.flag = mf->mark; mk.count = mf->marked_count;
    mf->tr[i] += delta;
    psimp__mf_mark(&mk, i);
    mf->marked_count = mk.count;
}

PSIMP__MAYBE_UNUSED static void psimp__mf_change_cap(psimp_maxflow *mf, psimp_index a, double delta)
{
    psimp__mf_marks mk;
    mk.list = mf->marked; mk.flag = mf->mark; mk.count = mf->marked_count;
    psimp__mf_add_cap(mf->rcap, mf->tr, mf->head, mf->sister, &mk, a, delta);
    mf->marked_count = mk.count;
}

PSIMP__MAYBE_UNUSED static void psimp__mf_solve_reuse(psimp_maxflow *mf)
{
    psimp__mf_run run;
    psimp__mf_run_init(&run, mf->parent, mf->nodes, mf->node_count, mf->sink, mf->tr, mf->rcap, mf->first, mf->head, mf->sister,
                       mf->orphans, mf->time);
    psimp__mf_solve_marked(&run, mf->marked, mf->marked_count, mf->mark);
    mf->marked_count = 0;
    mf->time = run.time;
    mf->solved = 1;
}

/* ---- alpha-expansion ---- */

PSIMP_API psimp_graphcut_options psimp_graphcut_options_default(void)
{
    psimp_graphcut_options o;
    memset(&o, 0, sizeof(o));
    o.max_cycles = 100;
    return o;
}

/* Pairwise cost of edge e with node `first` of the pair labelled la and the other lb. */
static double psimp__gc_pair(const psimp_graphcut_problem *p, psimp_index e, int i_is_u, psimp_index la, psimp_index lb)
{
    if (la == lb) return 0.0;
    if (!p->pairwise) return p->edge_weights ? p->edge_weights[e] : 1.0;
    return i_is_u ? p->pairwise(p->pairwise_user, e, la, lb) : p->pairwise(p->pairwise_user, e, lb, la);
}

/* Unary D_i(l), linear in the length of a sparse list. */
static double psimp__gc_unary(const psimp_graphcut_problem *p, size_t i, psimp_index l)
{
    psimp_index k;
    if (p->unary_dense) return p->unary_dense[i * p->label_count + l];
    for (k = p->unary_offsets[i]; k < p->unary_offsets[i + 1]; ++k)
        if (p->unary_labels[k] == l) return p->unary_costs[k];
    return p->unary_missing;
}

PSIMP_API double psimp_graphcut_energy(const psimp_graphcut_problem *p, const psimp_index *labels)
{
    double e = 0.0;
    size_t i;
    if (!p || (p->node_count && (!labels || !p->label_count))) return NAN;
    if (p->node_count && !p->unary_dense && !p->unary_offsets) return NAN;
    for (i = 0; i < p->node_count; ++i) {
        if (labels[i] >= p->label_count) return NAN;
        e += psimp__gc_unary(p, i, labels[i]);
    }
    for (i = 0; i < p->edge_count; ++i) {
        psimp_index u = p->edge_nodes[2 * i], v = p->edge_nodes[2 * i + 1];
        if (u >= p->node_count || v >= p->node_count) return NAN;
        e += psimp__gc_pair(p, (psimp_index)i, 1, labels[u], labels[v]);
    }
    return e;
}

/* 1 for NaN and -infinity (costs may be +infinity: forbidden). */
static int psimp__gc_bad_cost(double c) { return c != c || c < -DBL_MAX; }

static psimp_result psimp__gc_validate(const psimp_graphcut_problem *p, const psimp_index *labels)
{
    size_t i, n, nk;
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    n = p->node_count;
    if (n > PSIMP__MF_MAX_NODES || p->label_count > PSIMP__MF_MAX_NODES || p->edge_count > PSIMP__MF_MAX_ARCS / 2 - 1)
        return PSIMP_ERR_TOO_LARGE;
    if (n == 0) return p->edge_count ? PSIMP_ERR_INVALID_ARGUMENT : PSIMP_OK;
    if (!labels || p->label_count == 0) return PSIMP_ERR_INVALID_ARGUMENT;
    if (p->edge_count && !p->edge_nodes) return PSIMP_ERR_INVALID_ARGUMENT;
    if (p->unary_dense) {
        if (!psimp__size_mul(n, p->label_count, &nk)) return PSIMP_ERR_TOO_LARGE;
        for (i = 0; i < nk; ++i) if (psimp__gc_bad_cost(p->unary_dense[i])) return PSIMP_ERR_NONFINITE;
    } else {
        if (!p->unary_offsets) return PSIMP_ERR_INVALID_ARGUMENT;
        if (psimp__gc_bad_cost(p->unary_missing)) return PSIMP_ERR_NONFINITE;
        for (i = 0; i < n; ++i) if (p->unary_offsets[i + 1] < p->unary_offsets[i]) return PSIMP_ERR_INVALID_ARGUMENT;
        if (p->unary_offsets[n] > p->unary_offsets[0] && (!p->unary_labels || !p->unary_costs))
            return PSIMP_ERR_INVALID_ARGUMENT;
        for (i = p->unary_offsets[0]; i < p->unary_offsets[n]; ++i) {
            if (p->unary_labels[i] >= p->label_count) return PSIMP_ERR_INVALID_ARGUMENT;
            if (psimp__gc_bad_cost(p->unary_costs[i])) return PSIMP_ERR_NONFINITE;
        }
    }
    for (i = 0; i < 2 * p->edge_count; ++i) if (p->edge_nodes[i] >= n) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!p->pairwise && p->edge_weights)
        for (i = 0; i < p->edge_count; ++i) if (!psimp__isfinite(p->edge_weights[i])) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < n; ++i) if (labels[i] != PSIMP_NONE && labels[i] >= p->label_count) return PSIMP_ERR_INVALID_ARGUMENT;
    return PSIMP_OK;
}


/* The max-flow network of the expansion of one label: every node that may take the label (its
 * graph node gi), every edge between two of them as an arc from the lower node to the higher.
 * A full network (every node may take the label) uses the shared topology of the graph, and
 * gi == i; a partial one has its own. */
typedef struct psimp__gc_net {
    psimp_index *parent;               /* search trees (cap_nodes) */
    unsigned char *sink;               /* tree sides (cap_nodes) */
    double *tr;                        /* terminal residuals (cap_nodes) */
    double *ac;                        /* unary of the label per graph node (cap_nodes); not used by a
                                          full network of dense unaries (read in place) */
    double *rcap;                      /* arc residuals (cap_arcs) */
    psimp_index *labs;                 /* reuse: the labelling the network reflects (n); edge terms are
                                          recomputed from it rather than stored, to keep networks small */
    const psimp_index *first, *head, *sister; /* in use: own, or the shared ones when full */
    const psimp_index *half;           /* reuse: the half-edge of each arc at its tail */
    const psimp_index *gmap;           /* node -> graph node, or NONE (n) */
    const psimp_index *var;            /* graph node -> node */
    psimp_index *o_first, *o_head, *o_sister, *o_half, *o_gmap, *o_var; /* own topology (partial) */
    size_t nv, cap_nodes, cap_arcs, cap_ac, own_nodes, own_arcs;
    int built, full;
} psimp__gc_net;

/* Working state of one psimp_graphcut_expand call. */
typedef struct psimp__gc {
    const psimp_graphcut_problem *p;
    void *ctx;
    size_t n, k, m, nnz;
    int missing_allowed;       /* unary_missing finite: every node may take every label */
    int reuse;                 /* one network per label, updated between moves */
    int potts;                 /* pairwise == NULL */
    psimp_index *adj_off, *adj; /* incident half-edges of each node (n + 1, 2m), by edge: 2e at edge_nodes[2e], else 2e + 1 */
    psimp_index *adj_nb;       /* the other end of each (2m) */
    psimp_index *lab_off, *lab_node; /* candidate nodes of each label (k + 1, nnz), by node */
    double *lab_cost;
    double *cur;               /* unary of the current label (n) */
    double *scratch_cost;      /* (n) */
    psimp_index *list;         /* (n) scratch */
    psimp_index *init;         /* labelling as given, restored on error (n) */
    psimp_index *start;        /* the starting labelling, kept if rounding made the result worse (n) */
    size_t *last_try;          /* accepted-move count when each label was last tried (k) */
    psimp__gc_net *nets;       /* k networks when reusing, else 1 */
    size_t net_count;
    psimp_index *orphans;      /* (n) scratch of the solves */
    struct psimp__maxflow_node *state; /* (n) the solve state of the nodes of the network being solved */
    psimp_index clock;         /* of the search-tree heuristics, for every network */
    psimp__mf_marks mk;        /* changed nodes of the network being updated (n, n) */
    /* the graph as one network (self-loops left out), shared by the full networks; built once */
    psimp_index *ident;        /* i -> i (n): gmap and var of a full network */
    psimp_index *full_first, *full_head, *full_sister;
    psimp_index *full_low;     /* node i's arcs to lower nodes are [full_first[i], full_low[i]) */
    psimp_index *full_half;    /* the half-edge of each arc, at its tail */
    size_t full_arcs;
    int full_ready;
    psimp_index *pe_lo, *pe_hi, *pe_h; /* scratch of a partial build: its inner edges (ends, half-edge at hi; m) */
    double *pe_cap;
} psimp__gc;

static void psimp__gc_net_free(const psimp__gc *g, psimp__gc_net *net)
{
    void *c = g->ctx;
    size_t cn = net->cap_nodes, ca = net->cap_arcs, on = net->own_nodes, oa = net->own_arcs;
    psimp__free(c, net->parent, cn * sizeof(psimp_index));
    psimp__free(c, net->sink, cn);
    psimp__free(c, net->tr, cn * sizeof(double));
    psimp__free(c, net->ac, net->cap_ac * sizeof(double));
    psimp__free(c, net->rcap, ca * sizeof(double));
    psimp__free(c, net->labs, g->n * sizeof(psimp_index));
    psimp__free(c, net->o_first, (on + 1) * sizeof(psimp_index));
    psimp__free(c, net->o_var, on * sizeof(psimp_index));
    psimp__free(c, net->o_head, oa * sizeof(psimp_index));
    psimp__free(c, net->o_sister, oa * sizeof(psimp_index));
    psimp__free(c, net->o_half, oa * sizeof(psimp_index));
    psimp__free(c, net->o_gmap, g->n * sizeof(psimp_index));
}

static void psimp__gc_free(psimp__gc *g)
{
    void *c = g->ctx;
    size_t i;
    for (i = 0; i < g->net_count; ++i) psimp__gc_net_free(g, &g->nets[i]);
    psimp__free(c, g->nets, g->net_count * sizeof(psimp__gc_net));
    psimp__free(c, g->adj_off, (g->n + 1) * sizeof(psimp_index));
    psimp__free(c, g->adj, 2 * g->m * sizeof(psimp_index));
    psimp__free(c, g->adj_nb, 2 * g->m * sizeof(psimp_index));
    psimp__free(c, g->lab_off, (g->k + 1) * sizeof(psimp_index));
    psimp__free(c, g->lab_node, g->nnz * sizeof(psimp_index));
    psimp__free(c, g->lab_cost, g->nnz * sizeof(double));
    psimp__free(c, g->cur, g->n * sizeof(double));
    psimp__free(c, g->scratch_cost, g->n * sizeof(double));
    psimp__free(c, g->list, g->n * sizeof(psimp_index));
    psimp__free(c, g->init, g->n * sizeof(psimp_index));
    psimp__free(c, g->start, g->n * sizeof(psimp_index));
    psimp__free(c, g->last_try, g->k * sizeof(size_t));
    psimp__free(c, g->orphans, g->n * sizeof(psimp_index));
    psimp__free(c, g->state, g->n * sizeof(*g->state));
    psimp__free(c, g->mk.list, g->n * sizeof(psimp_index));
    psimp__free(c, g->mk.flag, g->n);
    psimp__free(c, g->ident, g->n * sizeof(psimp_index));
    psimp__free(c, g->full_first, (g->n + 1) * sizeof(psimp_index));
    psimp__free(c, g->full_head, g->full_arcs * sizeof(psimp_index));
    psimp__free(c, g->full_sister, g->full_arcs * sizeof(psimp_index));
    psimp__free(c, g->full_low, g->n * sizeof(psimp_index));
    psimp__free(c, g->full_half, g->full_arcs * sizeof(psimp_index));
    psimp__free(c, g->pe_lo, g->m * sizeof(psimp_index));
    psimp__free(c, g->pe_hi, g->m * sizeof(psimp_index));
    psimp__free(c, g->pe_h, g->m * sizeof(psimp_index));
    psimp__free(c, g->pe_cap, g->m * sizeof(double));
}

/* Incident edges of every node, counting sort by node (stable: by edge index). */
static void psimp__gc_build_adjacency(psimp__gc *g)
{
    const psimp_index *en = g->p->edge_nodes;
    size_t i;
    memset(g->adj_off, 0, (g->n + 1) * sizeof(psimp_index));
    for (i = 0; i < 2 * g->m; ++i) g->adj_off[en[i] + 1]++;
    for (i = 0; i < g->n; ++i) g->adj_off[i + 1] += g->adj_off[i];
    for (i = 0; i < 2 * g->m; ++i) {
        psimp_index pos = g->adj_off[en[i]]++;
        g->adj[pos] = (psimp_index)i;
        g->adj_nb[pos] = en[i ^ 1];
    }
    for (i = g->n; i > 0; --i) g->adj_off[i] = g->adj_off[i - 1];
    g->adj_off[0] = 0;
}

/* Number of unary entries that go into the label buckets (none for dense unaries, which are
 * read in place: a copy would only cost memory, hence page faults). */
static size_t psimp__gc_count_entries(const psimp_graphcut_problem *p)
{
    if (p->unary_dense) return 0;
    return p->node_count ? (size_t)(p->unary_offsets[p->node_count] - p->unary_offsets[0]) : 0;
}

/* Label buckets: for each label, its candidate nodes in increasing order with their costs:
 * every listed sparse entry (an INFINITY entry overrides a finite unary_missing). Dense: only
 * lab_off, whose differences count the finite entries of each label. Returns
 * PSIMP_ERR_INVALID_ARGUMENT for a label listed twice for a node. */
static psimp_result psimp__gc_build_buckets(psimp__gc *g)
{
    const psimp_graphcut_problem *p = g->p;
    size_t i, t, b, e;
    memset(g->lab_off, 0, (g->k + 1) * sizeof(psimp_index));
    for (i = 0; i < g->n; ++i) {
        if (p->unary_dense) {
            for (t = 0; t < g->k; ++t) g->lab_off[t + 1] += p->unary_dense[i * g->k + t] <= DBL_MAX;
        } else {
            for (t = p->unary_offsets[i]; t < p->unary_offsets[i + 1]; ++t) g->lab_off[p->unary_labels[t] + 1]++;
        }
    }
    for (t = 0; t < g->k; ++t) g->lab_off[t + 1] += g->lab_off[t];
    if (p->unary_dense) return PSIMP_OK;
    for (i = 0; i < g->n; ++i) {
        b = p->unary_dense ? 0 : p->unary_offsets[i];
        e = p->unary_dense ? g->k : p->unary_offsets[i + 1];
        for (t = b; t < e; ++t) {
            psimp_index l = p->unary_dense ? (psimp_index)t : p->unary_labels[t];
            double c = p->unary_dense ? p->unary_dense[i * g->k + t] : p->unary_costs[t];
            psimp_index pos;
            if (p->unary_dense && !(c <= DBL_MAX)) continue;
            pos = g->lab_off[l];
            g->lab_node[pos] = (psimp_index)i;
            g->lab_cost[pos] = c;
            g->lab_off[l] = pos + 1;
        }
    }
    for (t = g->k; t > 0; --t) g->lab_off[t] = g->lab_off[t - 1];
    g->lab_off[0] = 0;
    for (t = 0; t < g->k; ++t) /* nodes are increasing within a bucket: repeats are neighbours */
        for (i = (size_t)g->lab_off[t] + 1; i < g->lab_off[t + 1]; ++i)
            if (g->lab_node[i] == g->lab_node[i - 1]) return PSIMP_ERR_INVALID_ARGUMENT;
    return PSIMP_OK;
}

/* Cheapest allowed label of node i (ties to the lowest), or PSIMP_NONE. `mark` has room for the
 * longest sparse list + 1 and holds no value i + 1 on entry (it is used when unary_missing is
 * finite, to find the lowest unlisted label). */
static psimp_index psimp__gc_cheapest(const psimp__gc *g, size_t i, psimp_index *mark)
{
    const psimp_graphcut_problem *p = g->p;
    psimp_index best = PSIMP_NONE, l, t, b, e;
    double bc = HUGE_VAL, c;
    if (p->unary_dense) {
        for (l = 0; l < g->k; ++l) {
            c = p->unary_dense[i * g->k + l];
            if (c < bc) { bc = c; best = l; }
        }
        return best;
    }
    b = p->unary_offsets[i];
    e = p->unary_offsets[i + 1];
    for (t = b; t < e; ++t) {
        l = p->unary_labels[t];
        c = p->unary_costs[t];
        if (c < bc || (c == bc && c <= DBL_MAX && l < best)) { bc = c; best = l; }
        if (g->missing_allowed && l <= e - b) mark[l] = (psimp_index)(i + 1);
    }
    if (g->missing_allowed) {
        for (l = 0; l <= e - b && mark[l] == i + 1; ++l) {}
        if (l < g->k && (p->unary_missing < bc || (p->unary_missing == bc && l < best))) best = l;
    }
    return best;
}

/* Cost of edge e seen from node i (i_is_u: i is edge_nodes[2e]) with labels li and lj; Potts
 * inline (it is most of the work of a move). */
#define PSIMP__GC_PAIR(g, e, i_is_u, li, lj)                                                     \
    ((li) == (lj) ? 0.0                                                                        \
     : (g)->potts ? ((g)->p->edge_weights ? (g)->p->edge_weights[e] : 1.0)                     \
     : psimp__gc_pair((g)->p, (e), (i_is_u), (li), (lj)))

/* What edge e adds to the terminal weights (cost of switching minus cost of keeping) of its two
 * ends in the network of alpha (*cu for edge_nodes[2e], *cv for the other), and the capacity of
 * its arc lo -> hi when both ends are in it. With A = V(l_lo, l_hi), B = V(l_lo, alpha),
 * C = V(alpha, l_hi) and V(alpha, alpha) = 0:  E = A + (C - A) x_lo - C x_hi + (B + C - A)(1 - x_lo) x_hi.
 * B + C - A < 0 (not regular) is truncated: A is lowered to B + C for this move. An end outside
 * the network is a constant, so the edge is a unary of the other end. */
static void psimp__gc_edge_terms(const psimp__gc *g, const psimp__gc_net *net, psimp_index alpha, const psimp_index *labels,
                                 psimp_index e, double *cu, double *cv, double *cap)
{
    psimp_index u = g->p->edge_nodes[2 * e], v = g->p->edge_nodes[2 * e + 1], lu = labels[u], lv = labels[v];
    int inu = net->gmap[u] != PSIMP_NONE, inv = net->gmap[v] != PSIMP_NONE;
    *cu = *cv = *cap = 0.0;
    if (u == v) return;
    if (g->potts) { /* the same with V = w [labels differ], without the indirections */
        double w = g->p->edge_weights ? g->p->edge_weights[e] : 1.0;
        if (inu && inv) {
            double a = lu != lv ? w : 0.0, b = lu != alpha ? w : 0.0, c = lv != alpha ? w : 0.0, k;
            int lo_is_u = u < v;
            if (!lo_is_u) { double x = b; b = c; c = x; }
            k = b + c - a;
            if (k < 0.0) { a = b + c; k = 0.0; }
            *cap = k;
            *(lo_is_u ? cu : cv) = c - a;
            *(lo_is_u ? cv : cu) = -c;
        } else if (inu) {
            *cu = (lv != alpha ? w : 0.0) - (lu != lv ? w : 0.0);
        } else if (inv) {
            *cv = (lu != alpha ? w : 0.0) - (lu != lv ? w : 0.0);
        }
        return;
    }
    if (inu && inv) {
        int lo_is_u = u < v;
        psimp_index llo = lo_is_u ? lu : lv, lhi = lo_is_u ? lv : lu;
        double a = PSIMP__GC_PAIR(g, e, lo_is_u, llo, lhi), b = PSIMP__GC_PAIR(g, e, lo_is_u, llo, alpha);
        double c = PSIMP__GC_PAIR(g, e, lo_is_u, alpha, lhi), k = b + c - a;
        if (k < 0.0) { a = b + c; k = 0.0; }
        *cap = k;
        *(lo_is_u ? cu : cv) = c - a;
        *(lo_is_u ? cv : cu) = -c;
    } else if (inu) {
        *cu = PSIMP__GC_PAIR(g, e, 1, alpha, lv) - PSIMP__GC_PAIR(g, e, 1, lu, lv);
    } else if (inv) {
        *cv = PSIMP__GC_PAIR(g, e, 1, lu, alpha) - PSIMP__GC_PAIR(g, e, 1, lu, lv);
    }
}

/* The Potts terms of an edge between lo < hi, both in the network (as psimp__gc_edge_terms). */
static inline void psimp__gc_potts_terms(double w, psimp_index llo, psimp_index lhi, psimp_index alpha, double *clo,
                                         double *chi, double *cap)
{
    double a = w * (double)(llo != lhi), b = w * (double)(llo != alpha), c = w * (double)(lhi != alpha), k = b + c - a;
    if (k < 0.0) { a = b + c; k = 0.0; }
    *cap = k;
    *clo = c - a;
    *chi = -c;
}

/* Unary part of the terminal weight of node i (graph node gi). */
#define PSIMP__GC_UNARY_TR(g, net, alpha, labels, i, gi) \
    ((labels)[i] == (alpha) ? 0.0 : PSIMP__GC_AC(g, net, alpha, i, gi) - (g)->cur[i])
/* The unary of alpha for node i (graph node gi). */
#define PSIMP__GC_AC(g, net, alpha, i, gi) \
    ((net)->full && (g)->p->unary_dense ? (g)->p->unary_dense[(size_t)(i) * (g)->k + (alpha)] : (net)->ac[gi])



/* Node arrays for nv nodes (with the unaries of alpha when with_ac) and residuals for na arcs: a
 * kept network takes its own size, the one network of rebuilds the largest once. */
static psimp_result psimp__gc_net_reserve(psimp__gc *g, psimp__gc_net *net, size_t nv, size_t na, int with_ac)
{
    void *c = g->ctx;
    if (nv > net->cap_nodes) {
        size_t cap = g->reuse ? nv : g->n, old = net->cap_nodes;
        psimp__free(c, net->parent, old * sizeof(psimp_index));
        psimp__free(c, net->sink, old);
        psimp__free(c, net->tr, old * sizeof(double));
        net->parent = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, cap, sizeof(psimp_index)));
        net->sink = PSIMP__CAST(unsigned char *, psimp__alloc_array(c, cap, 1));
        net->tr = PSIMP__CAST(double *, psimp__alloc_array(c, cap, sizeof(double)));
        net->cap_nodes = cap;
        if (!net->parent || !net->sink || !net->tr) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (with_ac && nv > net->cap_ac) {
        size_t cap = g->reuse ? nv : g->n;
        psimp__free(c, net->ac, net->cap_ac * sizeof(double));
        net->ac = PSIMP__CAST(double *, psimp__alloc_array(c, cap, sizeof(double)));
        net->cap_ac = cap;
        if (!net->ac) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (na > net->cap_arcs) {
        size_t cap = g->reuse ? na : 2 * g->m;
        psimp__free(c, net->rcap, net->cap_arcs * sizeof(double));
        net->rcap = PSIMP__CAST(double *, psimp__alloc_array(c, cap, sizeof(double)));
        net->cap_arcs = cap;
        if (!net->rcap) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (g->reuse && !net->labs) {
        net->labs = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->n, sizeof(psimp_index)));
        if (!net->labs) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    return PSIMP_OK;
}

/* Own topology arrays of a partial network for nv nodes and na arcs. */
static psimp_result psimp__gc_net_reserve_own(psimp__gc *g, psimp__gc_net *net, size_t nv, size_t na)
{
    void *c = g->ctx;
    size_t i;
    if (!net->o_gmap) {
        net->o_gmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->n, sizeof(psimp_index)));
        if (!net->o_gmap) return PSIMP_ERR_OUT_OF_MEMORY;
        for (i = 0; i < g->n; ++i) net->o_gmap[i] = PSIMP_NONE;
    }
    if (nv > net->own_nodes || !net->o_first) {
        size_t cap = g->reuse ? nv : g->n, old = net->own_nodes;
        psimp__free(c, net->o_first, (old + 1) * sizeof(psimp_index));
        psimp__free(c, net->o_var, old * sizeof(psimp_index));
        net->o_first = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, cap + 1, sizeof(psimp_index)));
        net->o_var = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, cap, sizeof(psimp_index)));
        net->own_nodes = cap;
        if (!net->o_first || (cap && !net->o_var)) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (na > net->own_arcs) {
        size_t cap = g->reuse ? na : 2 * g->m, old = net->own_arcs;
        psimp__free(c, net->o_head, old * sizeof(psimp_index));
        psimp__free(c, net->o_sister, old * sizeof(psimp_index));
        psimp__free(c, net->o_half, old * sizeof(psimp_index));
        net->o_head = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, cap, sizeof(psimp_index)));
        net->o_sister = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, cap, sizeof(psimp_index)));
        net->o_half = g->reuse ? PSIMP__CAST(psimp_index *, psimp__alloc_array(c, cap, sizeof(psimp_index))) : NULL;
        net->own_arcs = cap;
        if (!net->o_head || !net->o_sister || (g->reuse && !net->o_half)) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    return PSIMP_OK;
}

/* The nodes that may take alpha, in increasing order (without those labelled alpha when
 * skip_alpha); returns how many. fill 1: a partial network's gmap, var, ac; 2: a full one's ac. */
static size_t psimp__gc_net_nodes(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels,
                                  int skip_alpha, int fill)
{
    const psimp_graphcut_problem *p = g->p;
    size_t nv = 0, i, t;
    if (p->unary_dense || g->missing_allowed) {
        if (!p->unary_dense) {
            for (i = 0; i < g->n; ++i) g->scratch_cost[i] = p->unary_missing;
            for (t = g->lab_off[alpha]; t < g->lab_off[alpha + 1]; ++t) g->scratch_cost[g->lab_node[t]] = g->lab_cost[t];
        }
        for (i = 0; i < g->n; ++i) {
            double c = p->unary_dense ? p->unary_dense[i * g->k + alpha] : g->scratch_cost[i];
            if (!(c <= DBL_MAX) || (skip_alpha && labels[i] == alpha)) continue;
            if (fill == 1) { net->o_gmap[i] = (psimp_index)nv; net->o_var[nv] = (psimp_index)i; net->ac[nv] = c; }
            else if (fill == 2) net->ac[i] = c;
            nv++;
        }
        return nv;
    }
    for (t = g->lab_off[alpha]; t < g->lab_off[alpha + 1]; ++t) {
        i = g->lab_node[t];
        if (!(g->lab_cost[t] <= DBL_MAX) || (skip_alpha && labels[i] == alpha)) continue;
        if (fill == 1) { net->o_gmap[i] = (psimp_index)nv; net->o_var[nv] = (psimp_index)i; net->ac[nv] = g->lab_cost[t]; }
        else if (fill == 2) net->ac[i] = g->lab_cost[t];
        nv++;
    }
    return nv;
}

/* The graph as one network, arcs sorted by tail in the order a partial build would give them;
 * shared by every full network. */
static psimp_result psimp__gc_full_topology(psimp__gc *g)
{
    const psimp_index *en = g->p->edge_nodes;
    psimp_index *cursor = g->list, acc = 0;
    void *c = g->ctx;
    size_t i, t, ne = 0;
    if (g->full_ready) return PSIMP_OK;
    for (i = 0; i < g->m; ++i) ne += en[2 * i] != en[2 * i + 1];
    g->full_arcs = 2 * ne;
    g->ident = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->n, sizeof(psimp_index)));
    g->full_first = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->n + 1, sizeof(psimp_index)));
    g->full_head = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->full_arcs, sizeof(psimp_index)));
    g->full_sister = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->full_arcs, sizeof(psimp_index)));
    g->full_low = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->n, sizeof(psimp_index)));
    g->full_half = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->full_arcs, sizeof(psimp_index)));
    if (!g->ident || !g->full_first || !g->full_low || (ne && (!g->full_head || !g->full_sister || !g->full_half)))
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < g->n; ++i) { /* degrees: every edge once, from its higher end */
        g->ident[i] = (psimp_index)i;
        cursor[i] = 0;
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) {
            psimp_index j = g->adj_nb[t];
            if (j < i) { cursor[i]++; cursor[j]++; }
        }
    }
    for (i = 0; i < g->n; ++i) {
        psimp_index d = cursor[i];
        g->full_first[i] = acc;
        cursor[i] = acc;
        acc += d;
    }
    g->full_first[g->n] = acc;
    for (i = 0; i < g->n; ++i) { /* a node's arcs to lower nodes come first: they are added here */
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) {
            psimp_index h = g->adj[t], j = g->adj_nb[t], a, b;
            if (j >= i) continue;
            a = cursor[j]++; /* the arc lo -> hi */
            b = cursor[i]++;
            g->full_head[a] = (psimp_index)i;
            g->full_sister[a] = b;
            g->full_half[a] = h ^ 1;
            g->full_head[b] = j;
            g->full_sister[b] = a;
            g->full_half[b] = h;
        }
        g->full_low[i] = cursor[i];
    }
    g->full_ready = 1;
    return PSIMP_OK;
}

/* Solves a freshly built network; a kept one records the labelling it reflects. */
static void psimp__gc_net_solve(psimp__gc *g, psimp__gc_net *net, const psimp_index *labels)
{
    psimp__mf_run run;
    psimp__mf_run_init(&run, net->parent, g->state, g->n, net->sink, net->tr, net->rcap, net->first, net->head, net->sister,
                       g->orphans, g->clock);
    psimp__mf_solve_fresh(&run, net->nv);
    g->clock = run.time;
    if (!g->reuse) return;
    memcpy(net->labs, labels, g->n * sizeof(psimp_index));
    net->built = 1;
}

/* Builds the full network of alpha on the shared topology and solves it. */
static psimp_result psimp__gc_build_full(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels)
{
    const double *w = g->p->edge_weights;
    psimp_result r;
    double *tr;
    size_t i;
    if ((r = psimp__gc_full_topology(g)) != PSIMP_OK) return r;
    if ((r = psimp__gc_net_reserve(g, net, g->n, g->full_arcs, !g->p->unary_dense)) != PSIMP_OK) return r;
    net->full = 1;
    net->first = g->full_first;
    net->head = g->full_head;
    net->sister = g->full_sister;
    net->half = g->full_half;
    net->gmap = net->var = g->ident;
    net->nv = g->n;
    tr = net->tr;
    if (g->p->unary_dense) {
        const double *col = g->p->unary_dense + alpha;
        for (i = 0; i < g->n; ++i) tr[i] = labels[i] == alpha ? 0.0 : col[i * g->k] - g->cur[i];
    } else {
        psimp__gc_net_nodes(g, net, alpha, labels, 0, 2);
        for (i = 0; i < g->n; ++i) tr[i] = PSIMP__GC_UNARY_TR(g, net, alpha, labels, i, i);
    }
    for (i = 0; i < g->n; ++i) { /* every edge once, from its higher end: the arcs b = i -> j < i */
        psimp_index b, end = g->full_low[i];
        for (b = g->full_first[i]; b < end; ++b) {
            psimp_index h = g->full_half[b], e = h >> 1, j = g->full_head[b];
            double cj, ci, cap;
            if (g->potts) {
                psimp__gc_potts_terms(w ? w[e] : 1.0, labels[j], labels[i], alpha, &cj, &ci, &cap);
                if (!(cap <= DBL_MAX)) return PSIMP_ERR_NONFINITE;
            } else {
                psimp__gc_edge_terms(g, net, alpha, labels, e, (h & 1) ? &cj : &ci, (h & 1) ? &ci : &cj, &cap);
                if (!psimp__isfinite(ci) || !psimp__isfinite(cj) || !psimp__isfinite(cap)) return PSIMP_ERR_NONFINITE;
            }
            tr[j] += cj;
            tr[i] += ci;
            net->rcap[g->full_sister[b]] = cap;
            net->rcap[b] = 0.0;
        }
    }
    psimp__gc_net_solve(g, net, labels);
    return PSIMP_OK;
}

/* Builds a partial network of alpha (at most nv nodes) with its own topology, arcs directly
 * sorted by tail, and solves it: one pass over the incident edges for the terms, then the arcs. */
static psimp_result psimp__gc_build_partial(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels,
                                            size_t nv)
{
    psimp_index *cursor = g->list, acc = 0, *first, *head, *sister;
    psimp_result r;
    double *tr;
    size_t ne = 0, gi, t, k;
    net->full = 0;
    if ((r = psimp__gc_net_reserve_own(g, net, nv, 0)) != PSIMP_OK) return r;
    if ((r = psimp__gc_net_reserve(g, net, nv, 0, 1)) != PSIMP_OK) return r;
    if (!g->pe_lo && g->m) { /* the inner edges of a build (m each) */
        g->pe_lo = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->m, sizeof(psimp_index)));
        g->pe_hi = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->m, sizeof(psimp_index)));
        g->pe_h = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->m, sizeof(psimp_index)));
        g->pe_cap = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, g->m, sizeof(double)));
        if (!g->pe_lo || !g->pe_hi || !g->pe_h || !g->pe_cap) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    net->gmap = net->o_gmap;
    net->var = net->o_var;
    net->nv = nv = psimp__gc_net_nodes(g, net, alpha, labels, !g->reuse, 1);
    tr = net->tr;
    for (gi = 0; gi < nv; ++gi) cursor[gi] = 0;
    for (gi = 0; gi < nv; ++gi) { /* one pass: terms of every edge (from its higher end when both are inside) */
        psimp_index i = net->var[gi];
        tr[gi] = PSIMP__GC_UNARY_TR(g, net, alpha, labels, i, gi);
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) {
            psimp_index h = g->adj[t], e = h >> 1, j = g->adj_nb[t], gj = net->gmap[j];
            double cu, cv, cap;
            if (j == i || (gj != PSIMP_NONE && j > i)) continue;
            psimp__gc_edge_terms(g, net, alpha, labels, e, &cu, &cv, &cap);
            if (!psimp__isfinite(cu) || !psimp__isfinite(cv) || !psimp__isfinite(cap)) return PSIMP_ERR_NONFINITE;
            tr[gi] += (h & 1) ? cv : cu;
            if (gj == PSIMP_NONE) continue;
            tr[gj] += (h & 1) ? cu : cv;
            g->pe_lo[ne] = gj;
            g->pe_hi[ne] = (psimp_index)gi;
            g->pe_h[ne] = h;
            g->pe_cap[ne++] = cap;
            cursor[gi]++;
            cursor[gj]++;
        }
    }
    if ((r = psimp__gc_net_reserve_own(g, net, nv, 2 * ne)) != PSIMP_OK) return r;
    if ((r = psimp__gc_net_reserve(g, net, nv, 2 * ne, 1)) != PSIMP_OK) return r;
    net->first = first = net->o_first;
    net->head = head = net->o_head;
    net->sister = sister = net->o_sister;
    net->half = net->o_half;
    for (gi = 0; gi < nv; ++gi) {
        psimp_index d = cursor[gi];
        first[gi] = acc;
        cursor[gi] = acc;
        acc += d;
    }
    first[nv] = acc;
    for (k = 0; k < ne; ++k) { /* arcs sorted by tail: lo -> hi at lo, its sister at hi */
        psimp_index lo = g->pe_lo[k], hi = g->pe_hi[k], a = cursor[lo]++, b = cursor[hi]++;
        head[a] = hi;
        sister[a] = b;
        net->rcap[a] = g->pe_cap[k];
        head[b] = lo;
        sister[b] = a;
        net->rcap[b] = 0.0;
        if (g->reuse) { net->o_half[a] = g->pe_h[k] ^ 1; net->o_half[b] = g->pe_h[k]; }
    }
    psimp__gc_net_solve(g, net, labels);
    return PSIMP_OK;
}

/* Builds the network of alpha from scratch and solves it: full when every node may take alpha. */
static psimp_result psimp__gc_net_build(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels)
{
    size_t all, listed = (size_t)(g->lab_off[alpha + 1] - g->lab_off[alpha]);
    net->nv = 0;
    if (g->p->unary_dense) all = listed;
    else if (!g->missing_allowed && listed < g->n && !g->reuse) all = listed; /* a bound is enough here */
    else all = psimp__gc_net_nodes(g, net, alpha, labels, 0, 0);
    if (all == g->n) return psimp__gc_build_full(g, net, alpha, labels);
    return psimp__gc_build_partial(g, net, alpha, labels, all);
}

/* Applies a new value of a stored term: the difference goes into the residual network. */
#define PSIMP__GC_SET_TR(g, net, stored, value, gnode)                                        \
    do {                                                                                       \
        if ((value) != (stored)) {                                                             \
            (net)->tr[gnode] += (value) - (stored);                                            \
            psimp__mf_mark(&(g)->mk, (gnode));                                                 \
            (stored) = (value);                                                                \
        }                                                                                      \
    } while (0)

/* psimp__gc_net_update's terms for a full network and Potts costs: the same operations in the
 * same order, without the indirections. */
static psimp_result psimp__gc_update_full_potts(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels,
                                                size_t *out_count)
{
    const psimp_index *labs = net->labs, *first = g->full_first, *low = g->full_low, *head = g->full_head;
    const psimp_index *sister = g->full_sister, *half = g->full_half;
    const double *w = g->p->edge_weights;
    size_t i, count = 0;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < g->n; ++i) {
        psimp_index a, li = labels[i], ii = (psimp_index)i;
        double un, un0, clo, chi, cap, olo, ohi, ocap, we;
        if (li == labs[i]) continue;
        g->list[count++] = ii;
        un = PSIMP__GC_UNARY_TR(g, net, alpha, labels, i, i);
        un0 = labs[i] == alpha ? 0.0 : PSIMP__GC_AC(g, net, alpha, i, i) - psimp__gc_unary(g->p, i, labs[i]); /* as last set */
        PSIMP__GC_SET_TR(g, net, un0, un, ii);
        for (a = first[i]; a < low[i]; ++a) { /* edges to lower nodes, unless done from there */
            psimp_index j = head[a], lj = labels[j], oj = labs[j];
            if (lj != oj) continue;
            we = w ? w[half[a] >> 1] : 1.0;
            psimp__gc_potts_terms(we, lj, li, alpha, &clo, &chi, &cap);
            psimp__gc_potts_terms(we, oj, labs[i], alpha, &olo, &ohi, &ocap); /* as last set */
            if (!(cap <= DBL_MAX)) { r = PSIMP_ERR_NONFINITE; continue; }
            PSIMP__GC_SET_TR(g, net, olo, clo, j);
            PSIMP__GC_SET_TR(g, net, ohi, chi, ii);
            if (cap != ocap) psimp__mf_add_cap(net->rcap, net->tr, head, sister, &g->mk, sister[a], cap - ocap);
        }
        for (a = low[i]; a < first[i + 1]; ++a) { /* edges to higher nodes */
            psimp_index j = head[a];
            we = w ? w[half[a] >> 1] : 1.0;
            psimp__gc_potts_terms(we, li, labels[j], alpha, &clo, &chi, &cap);
            psimp__gc_potts_terms(we, labs[i], labs[j], alpha, &olo, &ohi, &ocap);
            if (!(cap <= DBL_MAX)) { r = PSIMP_ERR_NONFINITE; continue; }
            PSIMP__GC_SET_TR(g, net, olo, clo, ii);
            PSIMP__GC_SET_TR(g, net, ohi, chi, j);
            if (cap != ocap) psimp__mf_add_cap(net->rcap, net->tr, head, sister, &g->mk, a, cap - ocap);
        }
    }
    *out_count = count;
    return r;
}

/* Brings the solved network of alpha up to the current labelling and solves it again, reusing
 * its flow and search trees (Kohli and Torr): only the terms of nodes whose label changed, and of
 * their edges, are recomputed; their differences go into the residual network. */
static psimp_result psimp__gc_net_update(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels)
{
    const psimp_index *labs = net->labs;
    size_t i, count = 0, k;
    psimp_result r = PSIMP_OK;
    if (net->full && g->potts) r = psimp__gc_update_full_potts(g, net, alpha, labels, &count);
    for (i = 0; i < g->n && !(net->full && g->potts); ++i) {
        psimp_index gi = net->gmap[i], t, a, ii = (psimp_index)i;
        double cu, cv, cap, ou, ov, ocap;
        if (labels[i] == labs[i]) continue;
        g->list[count++] = ii;
        if (gi != PSIMP_NONE) {
            double un = PSIMP__GC_UNARY_TR(g, net, alpha, labels, i, gi);
            double un0 = labs[i] == alpha ? 0.0 : PSIMP__GC_AC(g, net, alpha, i, gi) - psimp__gc_unary(g->p, i, labs[i]);
            PSIMP__GC_SET_TR(g, net, un0, un, gi);
        }
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) { /* edges with one end in the network */
            psimp_index h = g->adj[t], j = g->adj_nb[t], gj = net->gmap[j];
            if (j == i || (gi == PSIMP_NONE) == (gj == PSIMP_NONE)) continue; /* inner (below) or outside */
            if (j < i && labels[j] != labs[j]) continue; /* done from j */
            psimp__gc_edge_terms(g, net, alpha, labels, h >> 1, &cu, &cv, &cap);
            psimp__gc_edge_terms(g, net, alpha, labs, h >> 1, &ou, &ov, &ocap); /* as last set */
            if (!psimp__isfinite(cu) || !psimp__isfinite(cv)) { r = PSIMP_ERR_NONFINITE; continue; }
            if ((gi != PSIMP_NONE) == !(h & 1)) PSIMP__GC_SET_TR(g, net, ou, cu, gi != PSIMP_NONE ? gi : gj); /* the end inside is u */
            else PSIMP__GC_SET_TR(g, net, ov, cv, gi != PSIMP_NONE ? gi : gj);
        }
        if (gi == PSIMP_NONE) continue;
        for (a = net->first[gi]; a < net->first[gi + 1]; ++a) { /* inner edges: one arc of gi each */
            psimp_index gj = net->head[a], j = net->var[gj], h = net->half[a];
            if (j < ii && labels[j] != labs[j]) continue; /* done from j */
            psimp__gc_edge_terms(g, net, alpha, labels, h >> 1, &cu, &cv, &cap);
            psimp__gc_edge_terms(g, net, alpha, labs, h >> 1, &ou, &ov, &ocap);
            if (!psimp__isfinite(cu) || !psimp__isfinite(cv) || !psimp__isfinite(cap)) { r = PSIMP_ERR_NONFINITE; continue; }
            if (!(h & 1)) { PSIMP__GC_SET_TR(g, net, ou, cu, gi); PSIMP__GC_SET_TR(g, net, ov, cv, gj); } /* i is u */
            else { PSIMP__GC_SET_TR(g, net, ou, cu, gj); PSIMP__GC_SET_TR(g, net, ov, cv, gi); }
            if (cap != ocap) psimp__mf_add_cap(net->rcap, net->tr, net->head, net->sister, &g->mk, gi < gj ? a : net->sister[a], cap - ocap);
        }
    }
    for (k = 0; k < count; ++k) net->labs[g->list[k]] = labels[g->list[k]];
    if (r == PSIMP_OK && g->mk.count) {
        psimp__mf_run run;
        psimp__mf_run_init(&run, net->parent, g->state, g->n, net->sink, net->tr, net->rcap, net->first, net->head, net->sister,
                           g->orphans, g->clock);
        psimp__mf_solve_marked(&run, g->mk.list, g->mk.count, g->mk.flag);
        g->mk.count = 0;
        g->clock = run.time;
    }
    return r;
}

/* Graph node gj is on the sink side of the cut (it can still reach the sink). */
#define PSIMP__GC_SINK(net, gj) ((net)->parent[gj] != PSIMP_NONE && (net)->sink[gj])

/* Node j of the network switches to alpha in the cut. */
#define PSIMP__GC_SWITCHES(net, labels, alpha, j) \
    ((net)->gmap[j] != PSIMP_NONE && (labels)[j] != (alpha) && PSIMP__GC_SINK((net), (net)->gmap[j]))

/* True change of energy if the graph nodes sw[0..ns) (those on the sink side that do not have
 * alpha) switch to alpha; *out_mag gets the sum of the magnitudes involved (the scale of its
 * rounding error). */
static double psimp__gc_gain(const psimp__gc *g, const psimp__gc_net *net, psimp_index alpha, const psimp_index *labels,
                             const psimp_index *sw, size_t ns, double *out_mag)
{
    double delta = 0.0, mag = 0.0;
    size_t k, t;
    for (k = 0; k < ns; ++k) {
        psimp_index gi = sw[k], i = net->var[gi];
        double ac = PSIMP__GC_AC(g, net, alpha, i, gi);
        delta += ac - g->cur[i];
        mag += fabs(ac) + fabs(g->cur[i]);
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) {
            psimp_index e = g->adj[t] >> 1, j = g->adj_nb[t], nl;
            int i_is_u = !(g->adj[t] & 1), js;
            double vn, vo;
            if (j == i) continue;
            js = PSIMP__GC_SWITCHES(net, labels, alpha, j);
            if (js && j < i) continue; /* counted from the lower node */
            nl = js ? alpha : labels[j];
            vn = PSIMP__GC_PAIR(g, e, i_is_u, alpha, nl);
            vo = PSIMP__GC_PAIR(g, e, i_is_u, labels[i], labels[j]);
            delta += vn - vo;
            mag += fabs(vn) + fabs(vo);
        }
    }
    *out_mag = mag;
    return delta;
}

/* One expansion move of alpha; *out_tried / *out_accepted tell whether a cut was solved and kept. */
static psimp_result psimp__gc_move(psimp__gc *g, psimp_index alpha, psimp_index *labels, int *out_tried, int *out_accepted)
{
    psimp__gc_net *net = g->reuse ? &g->nets[alpha] : &g->nets[0];
    psimp_result r;
    size_t t, ns = 0;
    double delta, mag;
    *out_tried = *out_accepted = 0;
    if (g->reuse && net->built && net->full) { /* many changed nodes: a fresh network is cheaper than an update */
        size_t changed = 0;
        for (t = 0; t < g->n; ++t) changed += labels[t] != net->labs[t];
        if (changed > g->n / 5 * 2) net->built = 0;
    }
    r = g->reuse && net->built ? psimp__gc_net_update(g, net, alpha, labels) : psimp__gc_net_build(g, net, alpha, labels);
    if (r == PSIMP_OK && net->nv) {
        *out_tried = 1;
        for (t = 0; t < net->nv; ++t) /* the switching nodes, read before any label changes */
            if (net->sink[t] && net->parent[t] != PSIMP_NONE && labels[net->var[t]] != alpha) g->list[ns++] = (psimp_index)t;
        delta = psimp__gc_gain(g, net, alpha, labels, g->list, ns, &mag);
        if (!(delta - delta == 0.0)) r = PSIMP_ERR_NONFINITE;
        else if (delta < -1e-12 * mag) {
            *out_accepted = 1;
            for (t = 0; t < ns; ++t) {
                psimp_index gi = g->list[t];
                labels[net->var[gi]] = alpha;
                g->cur[net->var[gi]] = PSIMP__GC_AC(g, net, alpha, net->var[gi], gi);
            }
        }
    }
    if (!g->reuse && !net->full && net->o_gmap)
        for (t = 0; t < net->nv; ++t) net->o_gmap[net->o_var[t]] = PSIMP_NONE;
    return r;
}


/* Allocates the working state and the label buckets. */
static psimp_result psimp__gc_setup(psimp__gc *g, const psimp_graphcut_problem *p, const psimp_graphcut_options *o)
{
    void *ctx = o->alloc_ctx;
    size_t i, nets;
    double per_label;
    g->p = p;
    g->ctx = ctx;
    g->n = p->node_count;
    g->k = p->label_count;
    g->m = p->edge_count;
    g->missing_allowed = !p->unary_dense && p->unary_missing <= DBL_MAX;
    g->potts = !p->pairwise;
    g->nnz = psimp__gc_count_entries(p);
    if (g->nnz > PSIMP__MF_MAX_NODES) return PSIMP_ERR_TOO_LARGE;
    /* one network per label when they fit (about 68 bytes per node and 36 per edge each) */
    per_label = 68.0 * (double)g->n + 36.0 * (double)g->m;
    g->reuse = o->reuse_networks > 0 || (o->reuse_networks == 0 && per_label * (double)g->k <= 268435456.0);
    nets = g->reuse ? g->k : 1;
    g->adj_off = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n + 1, sizeof(psimp_index)));
    g->adj = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, 2 * g->m, sizeof(psimp_index)));
    g->adj_nb = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, 2 * g->m, sizeof(psimp_index)));
    g->lab_off = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->k + 1, sizeof(psimp_index)));
    g->lab_node = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->nnz, sizeof(psimp_index)));
    g->lab_cost = PSIMP__CAST(double *, psimp__alloc_array(ctx, g->nnz, sizeof(double)));
    g->cur = PSIMP__CAST(double *, psimp__alloc_array(ctx, g->n, sizeof(double)));
    g->scratch_cost = PSIMP__CAST(double *, psimp__alloc_array(ctx, g->n, sizeof(double)));
    g->list = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n, sizeof(psimp_index)));
    g->init = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n, sizeof(psimp_index)));
    g->start = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n, sizeof(psimp_index)));
    g->last_try = PSIMP__CAST(size_t *, psimp__alloc_array(ctx, g->k, sizeof(size_t)));
    g->orphans = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n, sizeof(psimp_index)));
    g->state = PSIMP__CAST(struct psimp__maxflow_node *, psimp__alloc_array(ctx, g->n, sizeof(*g->state)));
    g->mk.list = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n, sizeof(psimp_index)));
    g->mk.flag = PSIMP__CAST(unsigned char *, psimp__calloc_array(ctx, g->n, 1));
    g->nets = PSIMP__CAST(psimp__gc_net *, psimp__calloc_array(ctx, nets, sizeof(psimp__gc_net)));
    if (g->nets) g->net_count = nets;
    if (!g->adj_off || (g->m && (!g->adj || !g->adj_nb)) || !g->lab_off || (g->nnz && (!g->lab_node || !g->lab_cost)) ||
        !g->cur || !g->scratch_cost || !g->list || !g->init || !g->start || !g->last_try || !g->orphans || !g->state ||
        !g->mk.list || !g->mk.flag || !g->nets)
        return PSIMP_ERR_OUT_OF_MEMORY;
    psimp__gc_build_adjacency(g);
    for (i = 0; i < g->k; ++i) g->last_try[i] = (size_t)-1;
    return psimp__gc_build_buckets(g);
}


/* Replaces PSIMP_NONE labels by the cheapest (when `forbidden` is 0) or forbidden ones (when 1);
 * fills g->cur. Returns PSIMP_ERR_INVALID_ARGUMENT for a node with no allowed label. */
static psimp_result psimp__gc_fix_labels(psimp__gc *g, psimp_index *labels, int forbidden)
{
    const psimp_graphcut_problem *p = g->p;
    psimp_index *mark = NULL;
    size_t i, longest = 0;
    psimp_result r = PSIMP_OK;
    if (g->missing_allowed) {
        for (i = 0; i < g->n; ++i)
            if (p->unary_offsets[i + 1] - p->unary_offsets[i] > longest) longest = p->unary_offsets[i + 1] - p->unary_offsets[i];
        mark = PSIMP__CAST(psimp_index *, psimp__calloc_array(g->ctx, longest + 1, sizeof(psimp_index)));
        if (!mark) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < g->n && r == PSIMP_OK; ++i) {
        double c = labels[i] == PSIMP_NONE ? HUGE_VAL : psimp__gc_unary(p, i, labels[i]);
        if (labels[i] == PSIMP_NONE || (forbidden && !(c <= DBL_MAX))) {
            labels[i] = psimp__gc_cheapest(g, i, mark);
            if (labels[i] == PSIMP_NONE) r = PSIMP_ERR_INVALID_ARGUMENT;
            else c = psimp__gc_unary(p, i, labels[i]);
        }
        g->cur[i] = c;
    }
    psimp__free(g->ctx, mark, (longest + 1) * sizeof(psimp_index));
    return r;
}

/* Cycles over the labels until a cycle changes nothing. */
static psimp_result psimp__gc_cycles(psimp__gc *g, const psimp_graphcut_options *o, psimp_index *labels, psimp_graphcut_stats *st)
{
    int cycle, max_cycles = o->max_cycles > 0 ? o->max_cycles : 100, tried, accepted, changed;
    size_t version = 0, alpha;
    double scale = 1.0;
    psimp_result r;
    for (cycle = 0; cycle < max_cycles; ++cycle) {
        st->cycles = cycle + 1;
        changed = 0;
        for (alpha = 0; alpha < g->k; ++alpha) {
            if (g->last_try[alpha] == version) continue; /* nothing changed since: same result */
            if (!g->missing_allowed && g->lab_off[alpha] == g->lab_off[alpha + 1]) continue;
            if (o->progress && o->progress(o->progress_user, "graphcut", 1.0 - scale * (1.0 - 0.5 * (double)alpha / (double)g->k)))
                return PSIMP_ERR_CANCELLED;
            r = psimp__gc_move(g, (psimp_index)alpha, labels, &tried, &accepted);
            if (r != PSIMP_OK) return r;
            st->moves_tried += (size_t)tried;
            st->moves_accepted += (size_t)accepted;
            version += (size_t)accepted;
            changed |= accepted;
            g->last_try[alpha] = version;
        }
        scale *= 0.5;
        if (!changed) { st->converged = 1; break; }
    }
    if (o->progress && o->progress(o->progress_user, "graphcut", 1.0)) return PSIMP_ERR_CANCELLED;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_graphcut_expand_stats(const psimp_graphcut_problem *problem, const psimp_graphcut_options *opt,
                                                   psimp_index *labels, double *out_energy_before,
                                                   double *out_energy_after, psimp_graphcut_stats *out_stats)
{
    psimp_graphcut_options o = opt ? *opt : psimp_graphcut_options_default();
    psimp_graphcut_stats st;
    psimp__gc g;
    psimp_result r;
    double before = 0.0, after = 0.0;
    int have_init = 0;
    memset(&g, 0, sizeof(g));
    memset(&st, 0, sizeof(st));
    r = psimp__gc_validate(problem, labels);
    if (r == PSIMP_OK && problem->node_count == 0) st.converged = 1;
    if (r != PSIMP_OK || problem->node_count == 0) goto done;
    r = psimp__gc_setup(&g, problem, &o);
    if (r != PSIMP_OK) goto done;
    memcpy(g.init, labels, g.n * sizeof(psimp_index));
    have_init = 1;
    r = psimp__gc_fix_labels(&g, labels, 0);
    if (r != PSIMP_OK) goto done;
    before = psimp_graphcut_energy(problem, labels);
    if (before != before) { r = PSIMP_ERR_NONFINITE; goto done; }
    memcpy(g.start, labels, g.n * sizeof(psimp_index));
    r = psimp__gc_fix_labels(&g, labels, 1);
    if (r == PSIMP_OK) r = psimp__gc_cycles(&g, &o, labels, &st);
    if (r != PSIMP_OK) goto done;
    after = psimp_graphcut_energy(problem, labels);
    if (!psimp__isfinite(after)) { r = PSIMP_ERR_NONFINITE; goto done; } /* unaries are finite now */
    if (after > before) { /* only rounding can get here: keep the start */
        memcpy(labels, g.start, g.n * sizeof(psimp_index));
        after = before;
    }
done:
    if (r != PSIMP_OK) {
        if (have_init) memcpy(labels, g.init, g.n * sizeof(psimp_index));
        before = after = 0.0;
        memset(&st, 0, sizeof(st));
    }
    if (out_energy_before) *out_energy_before = before;
    if (out_energy_after) *out_energy_after = after;
    if (out_stats) *out_stats = st;
    psimp__gc_free(&g);
    return r;
}

PSIMP_API psimp_result psimp_graphcut_expand(const psimp_graphcut_problem *problem, const psimp_graphcut_options *opt,
                                             psimp_index *labels, double *out_energy_before, double *out_energy_after)
{
    return psimp_graphcut_expand_stats(problem, opt, labels, out_energy_before, out_energy_after, NULL);
}

/* ---- text format ---- */
typedef struct psimp__gct {
    const char *s;
    size_t size, pos, line; /* line: 1-based number of the current line */
    const char *lb;         /* current line and its length (without the newline) */
    size_t ll, tp;          /* tp: position of the next token in the line */
} psimp__gct;

static int psimp__gct_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/* Moves to the next line that is neither blank nor a comment; 0 at the end of the text. */
static int psimp__gct_next_line(psimp__gct *r)
{
    while (r->pos < r->size) {
        size_t b = r->pos, e = b, k;
        while (e < r->size && r->s[e] != '\n') ++e;
        r->pos = e < r->size ? e + 1 : e;
        r->line++;
        for (k = b; k < e && psimp__gct_space(r->s[k]); ++k) {}
        if (k == e || r->s[k] == '#') continue;
        r->lb = r->s + b;
        r->ll = e - b;
        r->tp = 0;
        return 1;
    }
    return 0;
}

/* Next whitespace-separated token of the current line; 0 when there is none. */
static int psimp__gct_token(psimp__gct *r, const char **tok, size_t *len)
{
    size_t b;
    while (r->tp < r->ll && psimp__gct_space(r->lb[r->tp])) r->tp++;
    if (r->tp >= r->ll) return 0;
    b = r->tp;
    while (r->tp < r->ll && !psimp__gct_space(r->lb[r->tp])) r->tp++;
    *tok = r->lb + b;
    *len = r->tp - b;
    return 1;
}

static int psimp__gct_uint(psimp__gct *r, size_t max, size_t *out)
{
    const char *t;
    size_t len, i, v = 0;
    if (!psimp__gct_token(r, &t, &len)) return 0;
    for (i = 0; i < len; ++i) {
        if (t[i] < '0' || t[i] > '9') return 0;
        v = v * 10 + (size_t)(t[i] - '0');
        if (v > max) return 0;
    }
    *out = v;
    return 1;
}

/* 1: a number (possibly infinite), 0: not a number, -1: NaN. */
static int psimp__gct_double(psimp__gct *r, double *out)
{
    const char *t;
    char buf[64], *end;
    size_t len;
    if (!psimp__gct_token(r, &t, &len) || len >= sizeof(buf)) return 0;
    memcpy(buf, t, len);
    buf[len] = '\0';
    *out = strtod(buf, &end);
    if (end != buf + len) return 0;
    return *out == *out ? 1 : -1;
}

static int psimp__gct_word(psimp__gct *r, const char *w)
{
    const char *t;
    size_t len;
    return psimp__gct_token(r, &t, &len) && len == strlen(w) && memcmp(t, w, len) == 0;
}

/* Reads `nodes N labels K edges E` and checks that the rest of the text can hold the numbers. */
static psimp_result psimp__gct_header(psimp__gct *r, size_t *n, size_t *k, size_t *m, psimp_diag *diag)
{
    const char *t;
    size_t len, count, e3;
    if (!psimp__gct_next_line(r)) { psimp__diag_set(diag, r->line, r->pos, "missing the line 'nodes N labels K edges E'"); return PSIMP_ERR_PARSE; }
    if (!psimp__gct_word(r, "nodes") || !psimp__gct_uint(r, PSIMP__MF_MAX_NODES, n) ||
        !psimp__gct_word(r, "labels") || !psimp__gct_uint(r, PSIMP__MF_MAX_NODES, k) ||
        !psimp__gct_word(r, "edges") || !psimp__gct_uint(r, PSIMP__MF_MAX_ARCS / 2 - 1, m) ||
        psimp__gct_token(r, &t, &len)) {
        psimp__diag_set(diag, r->line, r->pos, "expected 'nodes N labels K edges E' (non-negative integers)");
        return PSIMP_ERR_PARSE;
    }
    if (*n > 0 && *k == 0) { psimp__diag_set(diag, r->line, r->pos, "labels must be positive when there are nodes"); return PSIMP_ERR_PARSE; }
    if (*n == 0 && *m > 0) { psimp__diag_set(diag, r->line, r->pos, "edges given but no nodes"); return PSIMP_ERR_PARSE; }
    /* every number takes at least a character and a separator */
    if (!psimp__size_mul(*n, *k, &count) || !psimp__size_mul(*m, 3, &e3) || !psimp__size_add(count, e3, &count) ||
        count > (r->size - r->pos) / 2 + 1) {
        psimp__diag_set(diag, r->line, r->pos, "the file is too short for the costs and edges its header announces");
        return PSIMP_ERR_PARSE;
    }
    return PSIMP_OK;
}

static psimp_result psimp__gct_body(psimp__gct *r, psimp_graphcut_text *out, psimp_diag *diag)
{
    size_t n = out->problem.node_count, k = out->problem.label_count, m = out->problem.edge_count, i, j, u, v;
    const char *t;
    size_t len;
    int ok;
    for (i = 0; i < n; ++i) {
        if (!psimp__gct_next_line(r)) { psimp__diag_set(diag, r->line, r->pos, "end of file: fewer node lines than 'nodes N'"); return PSIMP_ERR_PARSE; }
        for (j = 0; j < k; ++j) {
            ok = psimp__gct_double(r, &out->unary[i * k + j]);
            if (ok == 0) { psimp__diag_set(diag, r->line, r->pos, "expected K numbers (unary costs) on a node line"); return PSIMP_ERR_PARSE; }
            if (ok < 0 || out->unary[i * k + j] < -DBL_MAX) { psimp__diag_set(diag, r->line, r->pos, "unary cost is NaN or -inf"); return PSIMP_ERR_NONFINITE; }
        }
        if (psimp__gct_token(r, &t, &len)) { psimp__diag_set(diag, r->line, r->pos, "more than K numbers on a node line"); return PSIMP_ERR_PARSE; }
    }
    for (i = 0; i < m; ++i) {
        if (!psimp__gct_next_line(r)) { psimp__diag_set(diag, r->line, r->pos, "end of file: fewer edge lines than 'edges E'"); return PSIMP_ERR_PARSE; }
        if (!psimp__gct_uint(r, (size_t)PSIMP_NONE, &u) || !psimp__gct_uint(r, (size_t)PSIMP_NONE, &v)) {
            psimp__diag_set(diag, r->line, r->pos, "expected 'u v w' with node indices u, v");
            return PSIMP_ERR_PARSE;
        }
        if (u >= n || v >= n) { psimp__diag_set(diag, r->line, r->pos, "edge node index out of range (0-based)"); return PSIMP_ERR_PARSE; }
        ok = psimp__gct_double(r, &out->edge_weights[i]);
        if (ok == 0 || psimp__gct_token(r, &t, &len)) { psimp__diag_set(diag, r->line, r->pos, "expected 'u v w' with a number w"); return PSIMP_ERR_PARSE; }
        if (ok < 0 || !psimp__isfinite(out->edge_weights[i])) { psimp__diag_set(diag, r->line, r->pos, "edge weight is not finite"); return PSIMP_ERR_NONFINITE; }
        out->edge_nodes[2 * i] = (psimp_index)u;
        out->edge_nodes[2 * i + 1] = (psimp_index)v;
    }
    if (psimp__gct_next_line(r)) { psimp__diag_set(diag, r->line, r->pos, "unexpected data after the last edge line"); return PSIMP_ERR_PARSE; }
    return PSIMP_OK;
}

PSIMP_API void psimp_graphcut_text_free(psimp_graphcut_text *t)
{
    void *ctx;
    if (!t) return;
    ctx = t->alloc_ctx;
    psimp__free(ctx, t->unary, t->problem.node_count * t->problem.label_count * sizeof(double));
    psimp__free(ctx, t->edge_nodes, 2 * t->problem.edge_count * sizeof(psimp_index));
    psimp__free(ctx, t->edge_weights, t->problem.edge_count * sizeof(double));
    memset(t, 0, sizeof(*t));
    t->alloc_ctx = ctx;
}

PSIMP_API psimp_result psimp_graphcut_parse_text(const char *text, size_t size, void *alloc_ctx,
                                                 psimp_graphcut_text *out, psimp_diag *diag)
{
    psimp__gct r;
    psimp_result res;
    size_t n = 0, k = 0, m = 0;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = alloc_ctx;
    if (diag) memset(diag, 0, sizeof(*diag));
    if (!text && size) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(&r, 0, sizeof(r));
    r.s = text;
    r.size = size;
    res = psimp__gct_header(&r, &n, &k, &m, diag);
    if (res != PSIMP_OK) return res;
    out->problem.node_count = n;
    out->problem.label_count = k;
    out->problem.edge_count = m;
    out->problem.unary_missing = HUGE_VAL;
    out->unary = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, n * k, sizeof(double)));
    out->edge_nodes = PSIMP__CAST(psimp_index *, psimp__alloc_array(alloc_ctx, 2 * m, sizeof(psimp_index)));
    out->edge_weights = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, m, sizeof(double)));
    if ((n && k && !out->unary) || (m && (!out->edge_nodes || !out->edge_weights))) res = PSIMP_ERR_OUT_OF_MEMORY;
    if (res == PSIMP_OK) res = psimp__gct_body(&r, out, diag);
    if (res != PSIMP_OK) { psimp_graphcut_text_free(out); return res; }
    out->problem.unary_dense = out->unary;
    out->problem.edge_nodes = out->edge_nodes;
    out->problem.edge_weights = out->edge_weights;
    return PSIMP_OK;
}

/* =========================================================================
 * >>lift   Labelling cells with planes, the 2.5D mesh (paper section 7)    [impl]
 * =========================================================================
 * Work is in "local" coordinates: world minus the partition's frame centre, metres, so UTM
 * magnitudes never meet the plane arithmetic. Labelling: grid over face bounding boxes -> point
 * bins -> candidates -> sparse unaries (eq. 14) + metric pairwise (eq. 15) -> alpha-expansion
 * -> refit of the used planes with ridge constraints.
 * Mesh: 3D vertices are (partition vertex, height) pairs, one per cluster of heights closer than
 * snap_z; crossings of two planes above an edge add a vertex on the edge. Same-label cells grow
 * into regions only while the region stays a disk, so each region is one simple polygon. Walls
 * are vertical pieces per edge, chained along a line through vertices where only those two
 * pieces meet on it (also where one side of the wall steps); every vertical side lists all the
 * vertex heights between its ends, so each mesh edge is shared by exactly two faces. A last
 * pass drops vertices of degree 2 that are collinear in every face that uses them. */

/* ---- scratch blocks freed together: one cleanup path ---- */
#define PSIMP__LIFT_MAX_TMP 40
typedef struct psimp__lift_tmp {
    void *ctx;
    int n;
    void *ptr[PSIMP__LIFT_MAX_TMP];
    size_t bytes[PSIMP__LIFT_MAX_TMP];
} psimp__lift_tmp;

static void *psimp__lift_tmp_alloc(psimp__lift_tmp *t, size_t count, size_t elem, int zero)
{
    size_t bytes;
    void *p;
    if (t->n >= PSIMP__LIFT_MAX_TMP) return NULL;
    if (count == 0) count = 1;
    if (!psimp__size_mul(count, elem, &bytes)) return NULL;
    p = psimp__alloc(t->ctx, bytes);
    if (!p) return NULL;
    if (zero) memset(p, 0, bytes);
    t->ptr[t->n] = p;
    t->bytes[t->n] = bytes;
    t->n++;
    return p;
}
static void psimp__lift_tmp_free(psimp__lift_tmp *t)
{
    while (t->n > 0) {
        t->n--;
        psimp__free(t->ctx, t->ptr[t->n], t->bytes[t->n]);
    }
}
#define PSIMP__LIFT_TMP(t, T, count, zero) PSIMP__CAST(T *, psimp__lift_tmp_alloc((t), (count), sizeof(T), (zero)))

typedef struct psimp__lift_cfg {
    double eps, mu, floor, vnz, snap, gcell, cap;
    size_t min_in;
    int max_cycles;
} psimp__lift_cfg;

static void psimp__lift_config(const psimp_lift_options *o, psimp__lift_cfg *c)
{
    c->eps = (o && o->epsilon_z > 0.0) ? o->epsilon_z : 0.5;
    c->mu = (o && o->mu > 0.0) ? o->mu : 0.5;
    c->floor = (o && o->facade_floor > 0.0) ? o->facade_floor : 0.05;
    if (c->floor > 1.0) c->floor = 1.0;
    c->vnz = (o && o->vertical_nz > 0.0) ? o->vertical_nz : 0.3;
    c->snap = (o && o->snap_z > 0.0) ? o->snap_z : 0.02;
    c->gcell = (o && o->ground_cell > 0.0) ? o->ground_cell : 0.0;
    c->min_in = (o && o->min_inliers > 0) ? o->min_inliers : 3;
    c->max_cycles = (o && o->max_cycles > 0) ? o->max_cycles : 100;
    c->cap = (o && o->pairwise_cap != 0.0) ? o->pairwise_cap : 2.0 * c->eps;
    if (!(c->cap > 0.0)) c->cap = HUGE_VAL;
}

PSIMP_API psimp_lift_options psimp_lift_options_default(void)
{
    psimp_lift_options o;
    memset(&o, 0, sizeof o);
    return o;
}

PSIMP_API void psimp_lift_labelling_free(psimp_lift_labelling *l)
{
    void *ctx;
    if (!l) return;
    ctx = l->alloc_ctx;
    psimp__free(ctx, l->face_label, l->face_count * sizeof(psimp_index));
    psimp__free(ctx, l->face_building, l->face_count * sizeof(psimp_index));
    psimp__free(ctx, l->face_points, l->face_count * sizeof(size_t));
    psimp__free(ctx, l->label_abc, l->label_count * 3 * sizeof(double));
    psimp__free(ctx, l->label_usable, l->label_count);
    memset(l, 0, sizeof(*l));
    l->alloc_ctx = ctx;
}

static int psimp__lift_progress(const psimp_lift_options *o, double f)
{
    return (o && o->progress) ? o->progress(o->progress_user, "lift", f) : 0;
}

/* The half-edge after h in its face. */
static psimp_index psimp__lift_next(const psimp_partition *p, psimp_index h)
{
    const psimp_partition_face *f = &p->faces[p->halfedges[h].face];
    return (h + 1 < f->first + f->count) ? h + 1 : f->first;
}

/* Local coordinates (metres, origin at the frame centre) of partition vertex v. */
static void psimp__lift_vxy(const psimp_partition *p, psimp_index v, double *x, double *y)
{
    *x = p->frame.scale * p->vertices[v].x;
    *y = p->frame.scale * p->vertices[v].y;
}

static double psimp__lift_face_area(const psimp_partition *p, psimp_index f)
{
    const psimp_partition_face *fc = &p->faces[f];
    double a = 0.0, x0, y0, x1, y1;
    psimp_index k;
    for (k = 0; k < fc->count; ++k) {
        psimp__lift_vxy(p, p->halfedges[fc->first + k].origin, &x0, &y0);
        psimp__lift_vxy(p, p->halfedges[fc->first + (k + 1) % fc->count].origin, &x1, &y1);
        a += x0 * y1 - x1 * y0;
    }
    return 0.5 * a;
}

static double psimp__lift_h(const double *abc, double x, double y) { return abc[0] * x + abc[1] * y + abc[2]; }

/* Checks the partition's indices, so the rest can trust them. */
static psimp_result psimp__lift_check_partition(const psimp_partition *p)
{
    size_t f, h;
    if (!p || !(p->frame.scale > 0.0) || !psimp__isfinite(p->frame.scale)) return PSIMP_ERR_INVALID_ARGUMENT;
    if (p->face_count >= PSIMP_NONE || p->halfedge_count >= PSIMP_NONE || p->vertex_count >= PSIMP_NONE)
        return PSIMP_ERR_TOO_LARGE;
    if ((p->face_count && !p->faces) || (p->halfedge_count && !p->halfedges) || (p->vertex_count && !p->vertices))
        return PSIMP_ERR_INVALID_ARGUMENT;
    for (f = 0; f < p->face_count; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        if (fc->count < 3 || fc->first > p->halfedge_count || fc->count > p->halfedge_count - fc->first)
            return PSIMP_ERR_INVALID_ARGUMENT;
    }
    for (h = 0; h < p->halfedge_count; ++h) {
        const psimp_partition_halfedge *e = &p->halfedges[h];
        if (e->origin >= p->vertex_count || e->face >= p->face_count || e->line >= p->line_count ||
            (e->twin != PSIMP_NONE && e->twin >= p->halfedge_count))
            return PSIMP_ERR_INVALID_ARGUMENT;
        if (h < p->faces[e->face].first || h >= p->faces[e->face].first + p->faces[e->face].count)
            return PSIMP_ERR_INVALID_ARGUMENT;
        if (e->twin != PSIMP_NONE && p->halfedges[e->twin].twin != h) return PSIMP_ERR_INVALID_ARGUMENT;
    }
    return PSIMP_OK;
}

/* ---- point location: uniform grid of face ids over face bounding boxes ---- */
typedef struct psimp__lift_grid {
    size_t nx, ny;
    double x0, y0, inv;    /* normalized frame */
    size_t *off;           /* nx * ny + 1 */
    psimp_index *ids;
} psimp__lift_grid;

static void psimp__lift_face_bbox(const psimp_partition *p, psimp_index f, double bb[4])
{
    const psimp_partition_face *fc = &p->faces[f];
    psimp_index k;
    bb[0] = bb[1] = HUGE_VAL;
    bb[2] = bb[3] = -HUGE_VAL;
    for (k = 0; k < fc->count; ++k) {
        const psimp_partition_vertex *v = &p->vertices[p->halfedges[fc->first + k].origin];
        if (v->x < bb[0]) bb[0] = v->x;
        if (v->y < bb[1]) bb[1] = v->y;
        if (v->x > bb[2]) bb[2] = v->x;
        if (v->y > bb[3]) bb[3] = v->y;
    }
}

static void psimp__lift_grid_range(const psimp__lift_grid *g, const double bb[4], size_t r[4])
{
    double c[4];
    int i;
    c[0] = (bb[0] - g->x0) * g->inv; c[1] = (bb[1] - g->y0) * g->inv;
    c[2] = (bb[2] - g->x0) * g->inv; c[3] = (bb[3] - g->y0) * g->inv;
    for (i = 0; i < 4; ++i) {
        double lim = (double)((i & 1) ? g->ny - 1 : g->nx - 1);
        if (!(c[i] > 0.0)) c[i] = 0.0;
        if (c[i] > lim) c[i] = lim;
        r[i] = (size_t)c[i];
    }
}

static psimp_result psimp__lift_grid_build(psimp__lift_tmp *t, const psimp_partition *p, psimp__lift_grid *g)
{
    double lo[2] = {HUGE_VAL, HUGE_VAL}, hi[2] = {-HUGE_VAL, -HUGE_VAL}, size, bb[4];
    size_t v, f, n, cells, total = 0, x, y, r[4];
    size_t *fill;
    for (v = 0; v < p->vertex_count; ++v) {
        double px = p->vertices[v].x, py = p->vertices[v].y;
        if (!psimp__isfinite(px) || !psimp__isfinite(py)) return PSIMP_ERR_NONFINITE;
        if (px < lo[0]) lo[0] = px;
        if (py < lo[1]) lo[1] = py;
        if (px > hi[0]) hi[0] = px;
        if (py > hi[1]) hi[1] = py;
    }
    n = 2 * (size_t)sqrt((double)p->face_count) + 1; /* about 4 grid cells per face */
    if (n > 4096) n = 4096;
    size = (hi[0] - lo[0] > hi[1] - lo[1]) ? hi[0] - lo[0] : hi[1] - lo[1];
    if (!(size > 0.0)) size = 1.0;
    g->x0 = lo[0];
    g->y0 = lo[1];
    g->inv = (double)n / size;
    g->nx = (size_t)((hi[0] - lo[0]) * g->inv) + 1;
    g->ny = (size_t)((hi[1] - lo[1]) * g->inv) + 1;
    if (g->nx > n) g->nx = n;
    if (g->ny > n) g->ny = n;
    cells = g->nx * g->ny;
    g->off = PSIMP__LIFT_TMP(t, size_t, cells + 1, 1);
    fill = PSIMP__LIFT_TMP(t, size_t, cells, 1);
    if (!g->off || !fill) return PSIMP_ERR_OUT_OF_MEMORY;
    for (f = 0; f < p->face_count; ++f) {
        psimp__lift_face_bbox(p, (psimp_index)f, bb);
        psimp__lift_grid_range(g, bb, r);
        for (y = r[1]; y <= r[3]; ++y)
            for (x = r[0]; x <= r[2]; ++x) g->off[y * g->nx + x + 1]++;
    }
    for (x = 0; x < cells; ++x) { total += g->off[x + 1]; g->off[x + 1] = total; }
    g->ids = PSIMP__LIFT_TMP(t, psimp_index, total, 0);
    if (!g->ids) return PSIMP_ERR_OUT_OF_MEMORY;
    for (f = 0; f < p->face_count; ++f) {
        psimp__lift_face_bbox(p, (psimp_index)f, bb);
        psimp__lift_grid_range(g, bb, r);
        for (y = r[1]; y <= r[3]; ++y)
            for (x = r[0]; x <= r[2]; ++x) {
                size_t c = y * g->nx + x;
                g->ids[g->off[c] + fill[c]++] = (psimp_index)f;
            }
    }
    return PSIMP_OK;
}

/* Smallest signed distance (normalized units) of (u, v) to the sides of face f: >= 0 inside.
 * eq: 3 per half-edge, the side's inward unit normal and offset (precomputed). */
static double psimp__lift_face_margin(const psimp_partition *p, const double *eq, psimp_index f, double u, double v)
{
    const psimp_partition_face *fc = &p->faces[f];
    const double *e = eq + 3 * (size_t)fc->first;
    double m = HUGE_VAL;
    psimp_index k;
    for (k = 0; k < fc->count; ++k, e += 3) {
        double d = e[0] * u + e[1] * v + e[2];
        if (d < m) { m = d; if (m < -1e-9) return m; }
    }
    return m;
}

/* The face containing normalized (u, v), or PSIMP_NONE; points on a shared side go to the
 * lowest face index; gaps of rounding size (1e-12) go to the nearest face. *hint: the last face
 * found (points come in runs), tried first when the point is strictly inside it. */
static psimp_index psimp__lift_locate(const psimp_partition *p, const psimp__lift_grid *g, const double *eq,
                                      double u, double v, psimp_index *hint)
{
    double cx = (u - g->x0) * g->inv, cy = (v - g->y0) * g->inv, best = -1e-12;
    size_t ix, iy, c, k;
    psimp_index found = PSIMP_NONE;
    if (*hint != PSIMP_NONE && psimp__lift_face_margin(p, eq, *hint, u, v) > 1e-12) return *hint;
    if (!(cx >= 0.0) || !(cy >= 0.0)) return PSIMP_NONE;
    ix = (size_t)cx;
    iy = (size_t)cy;
    if (ix >= g->nx) ix = g->nx - 1;
    if (iy >= g->ny) iy = g->ny - 1;
    c = iy * g->nx + ix;
    for (k = g->off[c]; k < g->off[c + 1]; ++k) {
        double m = psimp__lift_face_margin(p, eq, g->ids[k], u, v);
        if (m >= 0.0) { if (m > 1e-12) *hint = g->ids[k]; return g->ids[k]; }
        if (m > best) { best = m; found = g->ids[k]; }
    }
    return found;
}

/* Side equations of every half-edge (see psimp__lift_face_margin). */
static double *psimp__lift_side_eqs(psimp__lift_tmp *t, const psimp_partition *p)
{
    double *eq = PSIMP__LIFT_TMP(t, double, 3 * p->halfedge_count, 0);
    size_t h;
    if (!eq) return NULL;
    for (h = 0; h < p->halfedge_count; ++h) {
        const psimp_partition_vertex *a = &p->vertices[p->halfedges[h].origin];
        const psimp_partition_vertex *b = &p->vertices[p->halfedges[psimp__lift_next(p, (psimp_index)h)].origin];
        double dx = b->x - a->x, dy = b->y - a->y, len = sqrt(dx * dx + dy * dy);
        if (!(len > 0.0)) { eq[3 * h] = eq[3 * h + 1] = 0.0; eq[3 * h + 2] = HUGE_VAL; continue; }
        eq[3 * h] = -dy / len;
        eq[3 * h + 1] = dx / len;
        eq[3 * h + 2] = -(eq[3 * h] * a->x + eq[3 * h + 1] * a->y);
    }
    return eq;
}

/* ---- ground: trimmed least-squares plane through the lowest points ---- */
typedef struct psimp__lift_ls { double sxx, sxy, syy, sx, sy, n, sxz, syz, sz; } psimp__lift_ls;
static void psimp__lift_ls_add(psimp__lift_ls *s, double x, double y, double z)
{
    s->sxx += x * x; s->sxy += x * y; s->syy += y * y; s->sx += x; s->sy += y; s->n += 1.0;
    s->sxz += x * z; s->syz += y * z; s->sz += z;
}
/* Fits z = a x + b y + c; a horizontal plane at the mean when the fit is singular or steeper
 * than max_slope. Returns 0 when there is no point. */
static int psimp__lift_ls_solve(const psimp__lift_ls *s, double max_slope, double abc[3])
{
    double mx, my, cxx, cxy, cyy, cxz, cyz, det;
    if (s->n < 1.0) return 0;
    mx = s->sx / s->n; my = s->sy / s->n;
    abc[0] = abc[1] = 0.0;
    abc[2] = s->sz / s->n;
    if (s->n < 3.0) return 1;
    cxx = s->sxx - s->n * mx * mx; cxy = s->sxy - s->n * mx * my; cyy = s->syy - s->n * my * my;
    cxz = s->sxz - mx * s->sz; cyz = s->syz - my * s->sz;
    det = cxx * cyy - cxy * cxy;
    if (!(fabs(det) > 1e-12 * (cxx * cyy + 1e-300))) return 1;
    abc[0] = (cxz * cyy - cyz * cxy) / det;
    abc[1] = (cyz * cxx - cxz * cxy) / det;
    if (!psimp__isfinite(abc[0]) || !psimp__isfinite(abc[1]) || abc[0] * abc[0] + abc[1] * abc[1] > max_slope * max_slope) {
        abc[0] = abc[1] = 0.0;
        return 1;
    }
    abc[2] = s->sz / s->n - abc[0] * mx - abc[1] * my;
    return 1;
}

static int psimp__lift_cmp_double(const void *a, const void *b, void *ctx)
{
    double x = *(const double *)a, y = *(const double *)b;
    (void)ctx;
    return (x > y) - (x < y);
}

#define PSIMP__LIFT_LOW 8 /* robust minimum of a ground cell: its 8th lowest point (outliers) */
static psimp_result psimp__lift_fit_ground(psimp__lift_tmp *t, const psimp_lift_input *in,
                                           const psimp__lift_cfg *cfg, double abc[3])
{
    const psimp_partition *p = in->partition;
    double ox = p->frame.cx, oy = p->frame.cy, x0 = p->box[0] - ox, y0 = p->box[1] - oy;
    double w = p->box[2] - p->box[0], h = p->box[3] - p->box[1], gc = cfg->gcell, *mz, *low, win;
    size_t nx, ny, i, c, m = 0, it, j, *lown;
    size_t *minima;
    psimp_result r;
    abc[0] = abc[1] = abc[2] = 0.0;
    if (in->point_count == 0) return PSIMP_OK;
    if (!(gc > 0.0)) gc = sqrt(w * w + h * h) / 16.0;
    if (!(gc >= 10.0)) gc = 10.0;
    nx = (size_t)(w / gc) + 1; ny = (size_t)(h / gc) + 1;
    if (nx > 256) nx = 256;
    if (ny > 256) ny = 256;
    minima = PSIMP__LIFT_TMP(t, size_t, nx * ny * PSIMP__LIFT_LOW, 0);
    low = PSIMP__LIFT_TMP(t, double, nx * ny * PSIMP__LIFT_LOW, 0);
    lown = PSIMP__LIFT_TMP(t, size_t, nx * ny, 1);
    mz = PSIMP__LIFT_TMP(t, double, nx * ny, 0);
    if (!minima || !low || !lown || !mz) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < in->point_count; ++i) { /* the PSIMP__LIFT_LOW lowest points of each cell */
        const double *q = in->xyz + 3 * i;
        double gx = (q[0] - ox - x0) / gc, gy = (q[1] - oy - y0) / gc, *L;
        size_t *I, n;
        if (!(gx >= 0.0 && gy >= 0.0 && gx < (double)nx && gy < (double)ny) || !psimp__isfinite(q[2])) continue;
        c = (size_t)gy * nx + (size_t)gx;
        L = low + c * PSIMP__LIFT_LOW;
        I = minima + c * PSIMP__LIFT_LOW;
        n = lown[c];
        if (n == PSIMP__LIFT_LOW && q[2] >= L[n - 1]) continue;
        if (n < PSIMP__LIFT_LOW) lown[c] = ++n;
        for (j = n - 1; j > 0 && L[j - 1] > q[2]; --j) { L[j] = L[j - 1]; I[j] = I[j - 1]; }
        L[j] = q[2];
        I[j] = i;
    }
    for (c = 0; c < nx * ny; ++c) {
        if (lown[c] < PSIMP__LIFT_LOW) { lown[c] = 0; continue; }
        minima[c] = minima[c * PSIMP__LIFT_LOW + PSIMP__LIFT_LOW - 1]; /* c <= c * LOW + LOW - 1 */
        mz[m++] = low[c * PSIMP__LIFT_LOW + PSIMP__LIFT_LOW - 1];
    }
    if (m == 0) return PSIMP_OK;
    if ((r = psimp__sort(t->ctx, mz, m, sizeof(double), psimp__lift_cmp_double, NULL)) != PSIMP_OK) return r;
    abc[2] = mz[m / 10];
    for (it = 0; it < 4; ++it) { /* minima within 1 m of the current plane */
        psimp__lift_ls s;
        memset(&s, 0, sizeof s);
        for (c = 0; c < nx * ny; ++c) {
            const double *q;
            if (lown[c] == 0) continue;
            q = in->xyz + 3 * minima[c];
            if (fabs(q[2] - psimp__lift_h(abc, q[0] - ox, q[1] - oy)) < 1.0)
                psimp__lift_ls_add(&s, q[0] - ox, q[1] - oy, q[2]);
        }
        if (!psimp__lift_ls_solve(&s, 0.2, abc)) break;
    }
    win = 0.5; /* then every point near it: the minima alone sit about 3 sigma low */
    for (it = 0; it < 3; ++it) {
        psimp__lift_ls s;
        double ss = 0.0, d;
        memset(&s, 0, sizeof s);
        for (i = 0; i < in->point_count; ++i) {
            const double *q = in->xyz + 3 * i;
            d = q[2] - psimp__lift_h(abc, q[0] - ox, q[1] - oy);
            if (fabs(d) < win) { psimp__lift_ls_add(&s, q[0] - ox, q[1] - oy, q[2]); ss += d * d; }
        }
        if (s.n < 3.0) break;
        win = 3.0 * sqrt(ss / s.n);
        if (win < 0.1) win = 0.1;
        if (win > 0.5) win = 0.5;
        psimp__lift_ls_solve(&s, 0.2, abc);
    }
    return PSIMP_OK;
}

/* ---- labelling ---- */
typedef struct psimp__lift_pair_user {
    double cap;          /* largest height difference counted */
    const double *abc;   /* 3 per label */
    const double *exy;   /* 4 per edge: local x1 y1 x2 y2 */
    const double *w;     /* mu * weight * length per edge */
} psimp__lift_pair_user;

static double psimp__lift_pairwise(void *user, psimp_index e, psimp_index lu, psimp_index lv)
{
    const psimp__lift_pair_user *u = PSIMP__CAST(const psimp__lift_pair_user *, user);
    const double *a = u->abc + 3 * (size_t)lu, *b = u->abc + 3 * (size_t)lv, *q = u->exy + 4 * (size_t)e;
    double d1 = fabs(psimp__lift_h(a, q[0], q[1]) - psimp__lift_h(b, q[0], q[1]));
    double d2 = fabs(psimp__lift_h(a, q[2], q[3]) - psimp__lift_h(b, q[2], q[3]));
    return u->w[e] * 0.5 * ((d1 < u->cap ? d1 : u->cap) + (d2 < u->cap ? d2 : u->cap));
}

/* p_e of the edge from (x1, y1) to (x2, y2) (world) on partition line `line`: mean facade
 * likelihood of the line's segments weighted by their overlap with the edge, or by their length
 * when none overlaps; 0.5 without information. */
static double psimp__lift_edge_facade(const psimp_lift_input *in, psimp_index line, double x1, double y1,
                                      double x2, double y2)
{
    const psimp_partition *p = in->partition;
    const psimp_partition_line *L = &p->lines[line];
    double dx = x2 - x1, dy = y2 - y1, len = sqrt(dx * dx + dy * dy), so = 0.0, sf = 0.0, sl = 0.0, slf = 0.0;
    psimp_index k;
    if (!in->segment_facade || L->segment_count == 0 || !(len > 0.0)) return 0.5;
    dx /= len; dy /= len;
    for (k = 0; k < L->segment_count; ++k) {
        size_t j = (size_t)L->segment_first + k, s;
        const psimp_segment2 *g;
        double t0, t1, lo, hi, f, sl_k;
        if (j >= p->line_segment_count) break;
        s = p->line_segments[j];
        if (s >= p->segment_count) continue;
        g = &p->segments[s];
        f = in->segment_facade[s];
        if (!(f >= 0.0)) f = 0.0;
        if (f > 1.0) f = 1.0;
        t0 = (g->x0 - x1) * dx + (g->y0 - y1) * dy;
        t1 = (g->x1 - x1) * dx + (g->y1 - y1) * dy;
        lo = t0 < t1 ? t0 : t1;
        hi = t0 < t1 ? t1 : t0;
        sl_k = hi - lo;
        sl += sl_k; slf += sl_k * f;
        if (lo < 0.0) lo = 0.0;
        if (hi > len) hi = len;
        if (hi > lo) { so += hi - lo; sf += (hi - lo) * f; }
    }
    if (so > 0.0) return sf / so;
    if (sl > 0.0) return slf / sl;
    return 0.5;
}

static void psimp__lift_sort_idx(psimp_index *a, size_t n)
{
    size_t i, j;
    for (i = 1; i < n; ++i) {
        psimp_index x = a[i];
        for (j = i; j > 0 && a[j - 1] > x; --j) a[j] = a[j - 1];
        a[j] = x;
    }
}

/* The labels a cell may take: planes with enough inliers in it or in an adjacent cell, plus the
 * ground. Writes them to out (NULL: count only) and returns how many. */
typedef struct psimp__lift_lab {
    const psimp_lift_input *in;
    const psimp__lift_cfg *cfg;
    const unsigned char *usable;
    const psimp_index *alias;
    size_t label_count;
    const size_t *pt_off;
    const psimp_index *pt_ids;
    const size_t *own_off;
    psimp_index *own;
    psimp_index *stamp, *cnt, *touched;
    psimp_index *cvis, *queue;   /* face_count stamps, PSIMP__LIFT_REACH queue */
} psimp__lift_lab;

static size_t psimp__lift_own(psimp__lift_lab *s, psimp_index c, psimp_index *out)
{
    size_t i, nt = 0, no = 0, np = s->pt_off[c + 1] - s->pt_off[c];
    for (i = s->pt_off[c]; i < s->pt_off[c + 1]; ++i) {
        int32_t k = s->in->point_planes[s->pt_ids[i]];
        psimp_index lab;
        if (k < 0 || (size_t)k >= s->in->plane_count) continue;
        lab = s->alias[(psimp_index)k + 1];
        if (!s->usable[lab]) continue;
        if (s->stamp[lab] != c) { s->stamp[lab] = c; s->cnt[lab] = 0; s->touched[nt++] = lab; }
        s->cnt[lab]++;
    }
    for (i = 0; i < nt; ++i) {
        psimp_index lab = s->touched[i];
        if (s->cnt[lab] >= s->cfg->min_in || 2 * (size_t)s->cnt[lab] >= np) {
            if (out) out[no] = lab;
            no++;
        }
    }
    return no;
}

#define PSIMP__LIFT_REACH 64 /* cells visited for the candidates of one cell, at most */
/* Cells without points are transparent: the candidates of a cell come from the cell, its
 * neighbours and, through empty neighbours, the first non-empty cells beyond them (a cluster of
 * slivers inside a roof would otherwise have the ground as its only candidate). */
static size_t psimp__lift_candidates(psimp__lift_lab *s, const psimp_partition *p, psimp_index c,
                                     psimp_index mark, psimp_index *out)
{
    size_t n = 0, i, head = 0, tail = 0;
    psimp_index k;
    if (out) out[n] = 0;
    n++;
    if (!s->in->point_planes) {
        for (i = 1; i < s->label_count; ++i)
            if (s->usable[i]) { if (out) out[n] = (psimp_index)i; n++; }
        return n;
    }
    s->queue[tail++] = c;
    s->cvis[c] = mark;
    while (head < tail) {
        psimp_index g = s->queue[head++];
        const psimp_partition_face *fc = &p->faces[g];
        for (i = s->own_off[g]; i < s->own_off[g + 1]; ++i) {
            psimp_index lab = s->own[i];
            if (s->stamp[lab] == mark) continue;
            s->stamp[lab] = mark;
            if (out) out[n] = lab;
            n++;
        }
        if (g != c && s->pt_off[g + 1] > s->pt_off[g]) continue; /* not transparent */
        for (k = 0; k < fc->count && tail < PSIMP__LIFT_REACH; ++k) {
            psimp_index t = p->halfedges[fc->first + k].twin, h;
            if (t == PSIMP_NONE) continue;
            h = p->halfedges[t].face;
            if (s->cvis[h] == mark) continue;
            s->cvis[h] = mark;
            s->queue[tail++] = h;
        }
    }
    if (out) psimp__lift_sort_idx(out, n);
    return n;
}

/* Planes detected twice (one roof split into regions): slopes within 3 degrees and heights
 * within eps/4 at both inlier centroids. The later plane becomes an alias of the earlier one, so
 * one roof is one label (fewer facets). O(planes^2). */
static void psimp__lift_alias(size_t n, const psimp__lift_cfg *cfg, const double *abc, unsigned char *usable,
                              const size_t *num, const double *cxy, psimp_index *alias)
{
    size_t k, l;
    for (l = 0; l < n; ++l) {
        const double *b = abc + 3 * (l + 1);
        if (!usable[l + 1] || !num[l]) continue;
        for (k = 0; k < l; ++k) {
            const double *a = abc + 3 * (k + 1);
            if (!usable[k + 1] || !num[k] || fabs(a[0] - b[0]) + fabs(a[1] - b[1]) > 0.05) continue;
            if (fabs(psimp__lift_h(a, cxy[2 * l], cxy[2 * l + 1]) - psimp__lift_h(b, cxy[2 * l], cxy[2 * l + 1])) > 0.25 * cfg->eps ||
                fabs(psimp__lift_h(a, cxy[2 * k], cxy[2 * k + 1]) - psimp__lift_h(b, cxy[2 * k], cxy[2 * k + 1])) > 0.25 * cfg->eps)
                continue;
            alias[l + 1] = (psimp_index)(k + 1);
            usable[l + 1] = 0;
            break;
        }
    }
}

/* Label planes in local coordinates; marks vertical planes and planes that are the ground. */
static psimp_result psimp__lift_labels(const psimp_lift_input *in, const psimp__lift_cfg *cfg,
                                       const double gabc[3], double *abc, unsigned char *usable,
                                       psimp_index *alias, psimp__lift_tmp *t)
{
    double ox = in->partition->frame.cx, oy = in->partition->frame.cy;
    double *sum = NULL, *cxy = NULL;
    size_t *num = NULL, k, i;
    abc[0] = gabc[0]; abc[1] = gabc[1]; abc[2] = gabc[2];
    usable[0] = 1;
    for (k = 0; k <= in->plane_count; ++k) alias[k] = (psimp_index)k;
    if (in->point_planes && in->plane_count) {
        sum = PSIMP__LIFT_TMP(t, double, in->plane_count, 1);
        num = PSIMP__LIFT_TMP(t, size_t, in->plane_count, 1);
        cxy = PSIMP__LIFT_TMP(t, double, 2 * in->plane_count, 1);
        if (!sum || !num || !cxy) return PSIMP_ERR_OUT_OF_MEMORY;
        for (i = 0; i < in->point_count; ++i) {
            int32_t pl = in->point_planes[i];
            const double *q = in->xyz + 3 * i;
            if (pl < 0 || (size_t)pl >= in->plane_count) continue;
            sum[pl] += q[2] - psimp__lift_h(gabc, q[0] - ox, q[1] - oy);
            cxy[2 * pl] += q[0] - ox;
            cxy[2 * pl + 1] += q[1] - oy;
            num[pl]++;
        }
        for (k = 0; k < in->plane_count; ++k)
            if (num[k]) { cxy[2 * k] /= (double)num[k]; cxy[2 * k + 1] /= (double)num[k]; }
    }
    for (k = 0; k < in->plane_count; ++k) {
        const psimp_plane3 *pl = &in->planes[k];
        double *a = abc + 3 * (k + 1), n = sqrt(pl->nx * pl->nx + pl->ny * pl->ny + pl->nz * pl->nz), off;
        usable[k + 1] = 0;
        a[0] = a[1] = 0.0;
        a[2] = gabc[2];
        if (!psimp__isfinite(n) || !psimp__isfinite(pl->d)) return PSIMP_ERR_NONFINITE;
        if (!(n > 0.0) || fabs(pl->nz) < cfg->vnz * n) continue;
        a[0] = -pl->nx / pl->nz;
        a[1] = -pl->ny / pl->nz;
        a[2] = -(pl->nx * ox + pl->ny * oy + pl->d) / pl->nz;
        usable[k + 1] = 1;
        /* a near-horizontal plane within eps/2 of the ground (on its inliers) is the ground */
        if (fabs(a[0] - gabc[0]) < 0.05 && fabs(a[1] - gabc[1]) < 0.05) {
            off = (num && num[k]) ? sum[k] / (double)num[k] : a[2] - gabc[2];
            if (fabs(off) < 0.5 * cfg->eps) usable[k + 1] = 0;
        }
    }
    if (cxy) psimp__lift_alias(in->plane_count, cfg, abc, usable, num, cxy, alias);
    return PSIMP_OK;
}

/* Bins every point to its face: pt_off (face_count + 1) and pt_ids. */
static psimp_result psimp__lift_bin(psimp__lift_tmp *t, const psimp_lift_input *in, size_t **pt_off,
                                    psimp_index **pt_ids, size_t *assigned)
{
    const psimp_partition *p = in->partition;
    psimp__lift_grid g;
    psimp_index *face_of, f, hint = PSIMP_NONE;
    size_t i, *fill;
    double *eq;
    psimp_result r;
    memset(&g, 0, sizeof g);
    *assigned = 0;
    if ((r = psimp__lift_grid_build(t, p, &g)) != PSIMP_OK) return r;
    if (!(eq = psimp__lift_side_eqs(t, p))) return PSIMP_ERR_OUT_OF_MEMORY;
    face_of = PSIMP__LIFT_TMP(t, psimp_index, in->point_count, 0);
    *pt_off = PSIMP__LIFT_TMP(t, size_t, p->face_count + 1, 1);
    fill = PSIMP__LIFT_TMP(t, size_t, p->face_count, 1);
    if (!face_of || !*pt_off || !fill) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < in->point_count; ++i) {
        const double *q = in->xyz + 3 * i;
        if (!psimp__isfinite(q[0]) || !psimp__isfinite(q[1]) || !psimp__isfinite(q[2])) return PSIMP_ERR_NONFINITE;
        f = psimp__lift_locate(p, &g, eq, (q[0] - p->frame.cx) / p->frame.scale, (q[1] - p->frame.cy) / p->frame.scale,
                               &hint);
        face_of[i] = f;
        if (f != PSIMP_NONE) { (*pt_off)[f + 1]++; (*assigned)++; }
    }
    for (i = 0; i < p->face_count; ++i) (*pt_off)[i + 1] += (*pt_off)[i];
    *pt_ids = PSIMP__LIFT_TMP(t, psimp_index, *assigned, 0);
    if (!*pt_ids) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < in->point_count; ++i)
        if ((f = face_of[i]) != PSIMP_NONE) (*pt_ids)[(*pt_off)[f] + fill[f]++] = (psimp_index)i;
    return PSIMP_OK;
}

/* Sparse unaries: candidates of every cell and their eq. 14 costs. */
static psimp_result psimp__lift_unaries(psimp__lift_tmp *t, psimp__lift_lab *s, const double *abc,
                                        psimp_index **off_out, psimp_index **lab_out, double **cost_out,
                                        size_t *entries)
{
    const psimp_partition *p = s->in->partition;
    size_t F = p->face_count, c, i, n, total = 0, k;
    psimp_index *off, *lab;
    double *cost, ox = p->frame.cx, oy = p->frame.cy;
    size_t *own_off;
    if (s->in->point_planes) { /* own lists, two passes */
        size_t own_total = 0;
        own_off = PSIMP__LIFT_TMP(t, size_t, F + 1, 1);
        if (!own_off) return PSIMP_ERR_OUT_OF_MEMORY;
        for (c = 0; c < F; ++c) own_off[c + 1] = own_off[c] + psimp__lift_own(s, (psimp_index)c, NULL);
        own_total = own_off[F];
        s->own = PSIMP__LIFT_TMP(t, psimp_index, own_total, 0);
        if (!s->own) return PSIMP_ERR_OUT_OF_MEMORY;
        for (i = 0; i < s->label_count; ++i) s->stamp[i] = PSIMP_NONE;
        for (c = 0; c < F; ++c) psimp__lift_own(s, (psimp_index)c, s->own + own_off[c]);
        s->own_off = own_off;
    }
    off = PSIMP__LIFT_TMP(t, psimp_index, F + 1, 1);
    if (!off) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < s->label_count; ++i) s->stamp[i] = PSIMP_NONE;
    for (c = 0; c < F; ++c) s->cvis[c] = PSIMP_NONE;
    for (c = 0; c < F; ++c) {
        n = psimp__lift_candidates(s, p, (psimp_index)c, (psimp_index)c, NULL);
        total += n;
        if (total >= PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
        off[c + 1] = (psimp_index)total;
    }
    lab = PSIMP__LIFT_TMP(t, psimp_index, total, 0);
    cost = PSIMP__LIFT_TMP(t, double, total, 1);
    if (!lab || !cost) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < s->label_count; ++i) s->stamp[i] = PSIMP_NONE;
    for (c = 0; c < F; ++c) s->cvis[c] = PSIMP_NONE;
    for (c = 0; c < F; ++c) {
        size_t np = s->pt_off[c + 1] - s->pt_off[c];
        double area = fabs(psimp__lift_face_area(p, (psimp_index)c));
        psimp__lift_candidates(s, p, (psimp_index)c, (psimp_index)c, lab + off[c]);
        if (np == 0) continue; /* empty cell: 0 for every candidate, the smoothness decides */
        for (k = off[c]; k < off[c + 1]; ++k) {
            const double *a = abc + 3 * (size_t)lab[k];
            double sum = 0.0;
            for (i = s->pt_off[c]; i < s->pt_off[c + 1]; ++i) {
                const double *q = s->in->xyz + 3 * (size_t)s->pt_ids[i];
                double d = fabs(q[2] - psimp__lift_h(a, q[0] - ox, q[1] - oy));
                sum += d < s->cfg->eps ? d : s->cfg->eps;
            }
            cost[k] = area * sum / (double)np;
        }
    }
    *off_out = off;
    *lab_out = lab;
    *cost_out = cost;
    *entries = total;
    return PSIMP_OK;
}

/* Graph edges (one per twin pair), their eq. 15 weights and endpoints. */
static psimp_result psimp__lift_edges(psimp__lift_tmp *t, const psimp_lift_input *in, const psimp__lift_cfg *cfg,
                                      psimp_index **nodes_out, double **w_out, double **xy_out, size_t *count)
{
    const psimp_partition *p = in->partition;
    size_t h, E = 0, e = 0;
    psimp_index *nodes;
    double *w, *xy;
    for (h = 0; h < p->halfedge_count; ++h)
        if (p->halfedges[h].twin != PSIMP_NONE && p->halfedges[h].twin > h) E++;
    nodes = PSIMP__LIFT_TMP(t, psimp_index, 2 * E, 0);
    w = PSIMP__LIFT_TMP(t, double, E, 0);
    xy = PSIMP__LIFT_TMP(t, double, 4 * E, 0);
    if (!nodes || !w || !xy) return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < p->halfedge_count; ++h) {
        const psimp_partition_halfedge *he = &p->halfedges[h];
        double *q = xy + 4 * e, len, pe, wt;
        if (he->twin == PSIMP_NONE || he->twin < h) continue;
        nodes[2 * e] = he->face;
        nodes[2 * e + 1] = p->halfedges[he->twin].face;
        psimp__lift_vxy(p, he->origin, &q[0], &q[1]);
        psimp__lift_vxy(p, p->halfedges[he->twin].origin, &q[2], &q[3]);
        len = sqrt((q[2] - q[0]) * (q[2] - q[0]) + (q[3] - q[1]) * (q[3] - q[1]));
        pe = psimp__lift_edge_facade(in, he->line, q[0] + p->frame.cx, q[1] + p->frame.cy,
                                     q[2] + p->frame.cx, q[3] + p->frame.cy);
        wt = 1.0 - pe;
        if (wt < cfg->floor) wt = cfg->floor;
        w[e] = cfg->mu * wt * len;
        e++;
    }
    *nodes_out = nodes;
    *w_out = w;
    *xy_out = xy;
    *count = E;
    return PSIMP_OK;
}

/* Buildings: connected components of non-ground cells, numbered by their lowest face. */
static psimp_result psimp__lift_buildings(psimp__lift_tmp *t, const psimp_partition *p, psimp_lift_labelling *l)
{
    psimp_index *queue = PSIMP__LIFT_TMP(t, psimp_index, p->face_count, 0);
    size_t f, head, tail, b = 0;
    psimp_index k;
    if (!queue) return PSIMP_ERR_OUT_OF_MEMORY;
    for (f = 0; f < p->face_count; ++f) l->face_building[f] = PSIMP_NONE;
    for (f = 0; f < p->face_count; ++f) {
        if (l->face_label[f] == 0 || l->face_building[f] != PSIMP_NONE) continue;
        head = tail = 0;
        queue[tail++] = (psimp_index)f;
        l->face_building[f] = (psimp_index)b;
        while (head < tail) {
            const psimp_partition_face *fc = &p->faces[queue[head++]];
            for (k = 0; k < fc->count; ++k) {
                psimp_index tw = p->halfedges[fc->first + k].twin, g;
                if (tw == PSIMP_NONE) continue;
                g = p->halfedges[tw].face;
                if (l->face_label[g] == 0 || l->face_building[g] != PSIMP_NONE) continue;
                l->face_building[g] = (psimp_index)b;
                queue[tail++] = g;
            }
        }
        b++;
    }
    l->building_count = b;
    return PSIMP_OK;
}

static psimp_result psimp__lift_validate_input(const psimp_lift_input *in)
{
    psimp_result r;
    if (!in) return PSIMP_ERR_INVALID_ARGUMENT;
    if ((r = psimp__lift_check_partition(in->partition)) != PSIMP_OK) return r;
    if ((in->point_count && !in->xyz) || (in->plane_count && !in->planes)) return PSIMP_ERR_INVALID_ARGUMENT;
    if (in->point_count >= PSIMP_NONE || in->plane_count >= PSIMP_NONE - 1) return PSIMP_ERR_TOO_LARGE;
    if (in->partition->face_count >= PSIMP_NONE / 2) return PSIMP_ERR_TOO_LARGE;
    return PSIMP_OK;
}

/* ---- refit of the used planes, with ridge constraints ----
 * Decision where the paper is silent: the detected planes come from region growing on the whole
 * cloud, and the partition lines from the simplified 2D arrangement, so two roof planes rarely
 * meet exactly on the edge between their cells; the mesh would need a sliver wall along every
 * ridge and hip. After the graph cut each used label is refitted (least squares) to the points
 * of its cells within a window around it, and every edge between two labels that cross at an
 * angle and lie within epsilon_z of each other at both ends (a ridge or a hip, not a step)
 * may constrain the two planes to meet at both ends. The 2D partition is never moved, so
 * footprint angles stay as they are. The edges are taken greedily, smallest gap first, and one
 * stays a wall when its group of labels could then not be fitted with every plane within 1.5
 * times its free RMS, or of the pooled RMS of all free fits when larger (a plane of a few points
 * fits them too well to judge by); an inconsistent set of constraints would flatten a roof.
 * Groups hold at most PSIMP__LIFT_RF_MAX labels (dense solves per trial). */
typedef struct psimp__lift_rf {
    double A[6];   /* normal matrix in (u, v, 1), u = x - cx, v = y - cy: uu uv u vv v 1 */
    double R[3];   /* sum of residual * (u, v, 1), residuals to the labelling's plane */
    double S, n;   /* sum of squared residuals, inlier count */
    double cx, cy, win;
    double d[3];   /* correction of the free fit: dz = d0 u + d1 v + d2 */
    double rms_free;
} psimp__lift_rf;
typedef struct psimp__lift_rc { psimp_index k, l; double x, y, dz, mul; } psimp__lift_rc;

/* Cholesky factor in place of the dense SPD matrix a (n x n, row major). Returns 0 when not SPD. */
static int psimp__lift_chol(double *a, size_t n)
{
    size_t i, j, k;
    for (j = 0; j < n; ++j) {
        double s = a[j * n + j];
        for (k = 0; k < j; ++k) s -= a[j * n + k] * a[j * n + k];
        if (!(s > 0.0)) return 0;
        a[j * n + j] = sqrt(s);
        for (i = j + 1; i < n; ++i) {
            double t = a[i * n + j];
            for (k = 0; k < j; ++k) t -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = t / a[j * n + j];
        }
    }
    return 1;
}
static void psimp__lift_chol_solve(const double *a, size_t n, double *x)
{
    size_t i, k;
    for (i = 0; i < n; ++i) {
        double s = x[i];
        for (k = 0; k < i; ++k) s -= a[i * n + k] * x[k];
        x[i] = s / a[i * n + i];
    }
    for (i = n; i-- > 0;) {
        double s = x[i];
        for (k = i + 1; k < n; ++k) s -= a[k * n + i] * x[k];
        x[i] = s / a[i * n + i];
    }
}

static void psimp__lift_sym3(const double *A, double M[9])
{
    M[0] = A[0]; M[1] = A[1]; M[2] = A[2];
    M[3] = A[1]; M[4] = A[3]; M[5] = A[4];
    M[6] = A[2]; M[7] = A[4]; M[8] = A[5];
}
/* Sum of squared residuals of label fit f after the correction d. */
static double psimp__lift_rss(const psimp__lift_rf *f, const double d[3])
{
    double M[9], q = 0.0;
    int i, j;
    psimp__lift_sym3(f->A, M);
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) q += d[i] * M[3 * i + j] * d[j];
    q += f->S - 2.0 * (f->R[0] * d[0] + f->R[1] * d[1] + f->R[2] * d[2]);
    return q > 0.0 ? q : 0.0;
}
/* Height of label k at local (x, y) after the correction d of its fit. */
static double psimp__lift_rf_h(const double *abc, const psimp__lift_rf *f, const double *d, double x, double y)
{
    return psimp__lift_h(abc, x, y) + d[0] * (x - f->cx) + d[1] * (y - f->cy) + d[2];
}

/* Normal equations of every used label on the points of its cells (two passes: window eps,
 * then three times the RMS of that), and the free fit of each. */
static void psimp__lift_rf_gather(const psimp_lift_input *in, const psimp__lift_cfg *cfg, const size_t *pt_off,
                                  const psimp_index *pt_ids, const psimp_lift_labelling *l, psimp__lift_rf *rf)
{
    const psimp_partition *p = in->partition;
    double ox = p->frame.cx, oy = p->frame.cy;
    size_t f, i, k, pass;
    for (pass = 0; pass < 2; ++pass) {
        for (f = 0; f < p->face_count; ++f) {
            psimp_index lab = l->face_label[f];
            psimp__lift_rf *q = &rf[lab];
            const double *abc = l->label_abc + 3 * (size_t)lab;
            if (lab == 0) continue;
            for (i = pt_off[f]; i < pt_off[f + 1]; ++i) {
                const double *P = in->xyz + 3 * (size_t)pt_ids[i];
                double x = P[0] - ox, y = P[1] - oy, r = P[2] - psimp__lift_h(abc, x, y), u, v;
                if (pass == 0) {
                    if (!(fabs(r) < cfg->eps)) continue;
                    q->cx += x; q->cy += y; q->S += r * r; q->n += 1.0;
                    continue;
                }
                if (!(fabs(r) < q->win)) continue;
                u = x - q->cx; v = y - q->cy;
                q->A[0] += u * u; q->A[1] += u * v; q->A[2] += u; q->A[3] += v * v; q->A[4] += v; q->A[5] += 1.0;
                q->R[0] += r * u; q->R[1] += r * v; q->R[2] += r; q->S += r * r; q->n += 1.0;
            }
        }
        if (pass > 0) break;
        for (k = 0; k < l->label_count; ++k) {
            psimp__lift_rf *q = &rf[k];
            if (q->n > 0.0) {
                q->cx /= q->n; q->cy /= q->n;
                q->win = 3.0 * sqrt(q->S / q->n);
                if (q->win > cfg->eps) q->win = cfg->eps;
                if (q->win < 1e-3) q->win = 1e-3;
            }
            q->S = q->n = 0.0;
        }
    }
    for (k = 1; k < l->label_count; ++k) { /* free fits: 3 x 3 solves */
        psimp__lift_rf *q = &rf[k];
        double M[9];
        q->d[0] = q->d[1] = q->d[2] = 0.0;
        if (q->n >= 3.0) {
            psimp__lift_sym3(q->A, M);
            q->d[0] = q->R[0]; q->d[1] = q->R[1]; q->d[2] = q->R[2];
            if (!psimp__lift_chol(M, 3)) { q->d[0] = q->d[1] = q->d[2] = 0.0; }
            else psimp__lift_chol_solve(M, 3, q->d);
            if (!psimp__isfinite(q->d[0]) || !psimp__isfinite(q->d[1]) || !psimp__isfinite(q->d[2]))
                q->d[0] = q->d[1] = q->d[2] = 0.0;
        }
        q->rms_free = q->n > 0.0 ? sqrt(psimp__lift_rss(q, q->d) / q->n) : 0.0;
    }
}

#define PSIMP__LIFT_RIDGE_SLOPE 0.05 /* planes whose slopes differ less never form a ridge */
#define PSIMP__LIFT_RF_MAX 32        /* labels in one constrained group, at most (dense solves) */

/* Ridge constraints (see above), heights measured with the free fits; dz is the height
 * difference of the labelling's planes at the point. */
static psimp_result psimp__lift_rf_constraints(const psimp_partition *p, const psimp__lift_cfg *cfg,
                                               const psimp_lift_labelling *l, const psimp__lift_rf *rf, void *ctx,
                                               psimp__lift_rc **out, size_t *count, size_t *cap)
{
    size_t h;
    psimp_result r;
    for (h = 0; h < p->halfedge_count; ++h) {
        const psimp_partition_halfedge *he = &p->halfedges[h];
        psimp_index k, b;
        const double *ak, *ab;
        double ga, gb, xy[4], key = 0.0;
        int end, ok = 1;
        if (he->twin == PSIMP_NONE || he->twin < h) continue;
        k = l->face_label[he->face];
        b = l->face_label[p->halfedges[he->twin].face];
        if (k == b || k == 0 || b == 0) continue;
        ak = l->label_abc + 3 * (size_t)k;
        ab = l->label_abc + 3 * (size_t)b;
        ga = ak[0] + rf[k].d[0] - ab[0] - rf[b].d[0];
        gb = ak[1] + rf[k].d[1] - ab[1] - rf[b].d[1];
        if (!(ga * ga + gb * gb >= PSIMP__LIFT_RIDGE_SLOPE * PSIMP__LIFT_RIDGE_SLOPE)) continue;
        psimp__lift_vxy(p, he->origin, &xy[0], &xy[1]);
        psimp__lift_vxy(p, p->halfedges[he->twin].origin, &xy[2], &xy[3]);
        for (end = 0; end < 2; ++end) {
            double x = xy[2 * end], y = xy[2 * end + 1];
            double dz = psimp__lift_rf_h(ak, &rf[k], rf[k].d, x, y) - psimp__lift_rf_h(ab, &rf[b], rf[b].d, x, y);
            if (!(fabs(dz) <= cfg->eps)) ok = 0;
            if (fabs(dz) > key) key = fabs(dz);
        }
        if (!ok) continue;
        if ((r = PSIMP__GROW(ctx, *out, *cap, *count + 2)) != PSIMP_OK) return r;
        for (end = 0; end < 2; ++end) {
            psimp__lift_rc *c = &(*out)[(*count)++];
            c->k = k; c->l = b;
            c->x = xy[2 * end]; c->y = xy[2 * end + 1];
            c->dz = psimp__lift_h(ak, c->x, c->y) - psimp__lift_h(ab, c->x, c->y);
            c->mul = key; /* the sort key until the constraint is solved */
        }
    }
    return PSIMP_OK;
}

/* Solves one group: members mem[0..n) (local index in loc[]), constraints con[0..m) (indices
 * into rc), by a penalty W with multiplier updates (augmented Lagrangian) on the dense normal
 * equations. Writes the corrections to d (3 per label). mat: (3n)^2 scratch, rhs: 3n. */
static void psimp__lift_rf_group(const psimp__lift_rf *rf, psimp__lift_rc *rc, const psimp_index *con, size_t m,
                                 const psimp_index *mem, size_t n, const psimp_index *loc, double *mat, double *rhs,
                                 double *d)
{
    size_t K = 3 * n, i, j, a, b, it, ix[6];
    double scale = 1.0, cmax = 1.0, W, cv[6];
    for (i = 0; i < n; ++i) {
        const psimp__lift_rf *q = &rf[mem[i]];
        if (q->A[0] > scale) scale = q->A[0];
        if (q->A[3] > scale) scale = q->A[3];
        if (q->A[5] > scale) scale = q->A[5];
    }
    for (j = 0; j < m; ++j) {
        psimp__lift_rc *c = &rc[con[j]];
        double u = c->x - rf[c->k].cx, v = c->y - rf[c->k].cy, s = u * u + v * v + 1.0;
        if (s > cmax) cmax = s;
        u = c->x - rf[c->l].cx; v = c->y - rf[c->l].cy; s = u * u + v * v + 1.0;
        if (s > cmax) cmax = s;
        c->mul = 0.0;
    }
    W = 1e3 * scale / cmax;
    memset(mat, 0, K * K * sizeof(double));
    for (i = 0; i < n; ++i) {
        double M[9];
        psimp__lift_sym3(rf[mem[i]].A, M);
        for (a = 0; a < 3; ++a) {
            for (b = 0; b < 3; ++b) mat[(3 * i + a) * K + 3 * i + b] = M[3 * a + b];
            mat[(3 * i + a) * K + 3 * i + a] += 1e-6 * scale; /* keeps labels without points solvable */
        }
    }
#define PSIMP__LIFT_RC_ROW(c)                                                                        \
    do {                                                                                             \
        cv[0] = (c)->x - rf[(c)->k].cx; cv[1] = (c)->y - rf[(c)->k].cy; cv[2] = 1.0;                 \
        cv[3] = -((c)->x - rf[(c)->l].cx); cv[4] = -((c)->y - rf[(c)->l].cy); cv[5] = -1.0;          \
        for (a = 0; a < 3; ++a) { ix[a] = 3 * (size_t)loc[(c)->k] + a; ix[3 + a] = 3 * (size_t)loc[(c)->l] + a; } \
    } while (0)
    for (j = 0; j < m; ++j) {
        PSIMP__LIFT_RC_ROW(&rc[con[j]]);
        for (a = 0; a < 6; ++a)
            for (b = 0; b < 6; ++b) mat[ix[a] * K + ix[b]] += W * cv[a] * cv[b];
    }
    if (!psimp__lift_chol(mat, K)) { /* not expected (the diagonal shift): keep the free fits */
        for (i = 0; i < n; ++i)
            for (a = 0; a < 3; ++a) d[3 * (size_t)mem[i] + a] = rf[mem[i]].d[a];
        return;
    }
    for (it = 0; it < 16; ++it) { /* W (c . x + dz + mul)^2, then mul += c . x + dz */
        double worst = 0.0;
        for (i = 0; i < n; ++i)
            for (a = 0; a < 3; ++a) rhs[3 * i + a] = rf[mem[i]].R[a];
        for (j = 0; j < m; ++j) {
            const psimp__lift_rc *c = &rc[con[j]];
            PSIMP__LIFT_RC_ROW(c);
            for (a = 0; a < 6; ++a) rhs[ix[a]] -= W * cv[a] * (c->dz + c->mul);
        }
        psimp__lift_chol_solve(mat, K, rhs);
        for (j = 0; j < m; ++j) {
            psimp__lift_rc *c = &rc[con[j]];
            double g = c->dz;
            PSIMP__LIFT_RC_ROW(c);
            for (a = 0; a < 6; ++a) g += cv[a] * rhs[ix[a]];
            c->mul += g;
            if (fabs(g) > worst) worst = fabs(g);
        }
        if (worst < 1e-9) break;
    }
#undef PSIMP__LIFT_RC_ROW
    for (i = 0; i < n; ++i)
        for (a = 0; a < 3; ++a) d[3 * (size_t)mem[i] + a] = rhs[3 * i + a];
}

/* Greedy over the ridge edges, most consistent first (smallest height gap of the free fits):
 * an edge joins the constraints when the group of labels it connects (through the edges
 * already in) can still be fitted with no plane worse than its free fit by more than half its
 * free RMS; else it stays a wall. Each trial solves that group only. */
typedef struct psimp__lift_rfs {
    psimp__lift_rf *rf; psimp__lift_rc *rc; size_t nrc, L, ne;
    size_t *le_off; psimp_index *le;        /* candidate edges of each label (CSR) */
    psimp_index *order, *mem, *loc, *con, *estamp, *lstamp;
    unsigned char *active, *solved;
    double *d, *dtry, *mat, *rhs;
    double sigma;                           /* pooled RMS of the free fits (the noise) */
} psimp__lift_rfs;

static int psimp__lift_rc_cmp(const void *a, const void *b, void *ctx)
{
    const psimp__lift_rc *rc = PSIMP__CAST(const psimp__lift_rc *, ctx);
    psimp_index i = *(const psimp_index *)a, j = *(const psimp_index *)b;
    double x = rc[2 * (size_t)i].mul, y = rc[2 * (size_t)j].mul; /* mul holds the sort key here */
    if (x != y) return x < y ? -1 : 1;
    return (i > j) - (i < j);
}

/* Tries edge e: its group through the active edges, solved and checked. 1 when accepted. */
static int psimp__lift_rf_try(psimp__lift_rfs *s, psimp_index e)
{
    size_t n = 0, m = 0, head = 0, i, j, a;
    psimp_index start = s->rc[2 * (size_t)e].k;
    s->active[e] = 1;
    s->mem[n++] = start;
    s->lstamp[start] = e;
    while (head < n) { /* labels and constraints of the group */
        psimp_index k = s->mem[head++];
        for (j = s->le_off[k]; j < s->le_off[k + 1]; ++j) {
            psimp_index f = s->le[j], o;
            if (!s->active[f] || s->estamp[f] == e) continue;
            s->estamp[f] = e;
            s->con[m++] = 2 * f;
            s->con[m++] = 2 * f + 1;
            o = s->rc[2 * (size_t)f].k == k ? s->rc[2 * (size_t)f].l : s->rc[2 * (size_t)f].k;
            if (s->lstamp[o] == e) continue;
            if (n >= PSIMP__LIFT_RF_MAX) { s->active[e] = 0; return 0; }
            s->lstamp[o] = e;
            s->mem[n++] = o;
        }
    }
    for (i = 0; i < n; ++i) s->loc[s->mem[i]] = (psimp_index)i;
    psimp__lift_rf_group(s->rf, s->rc, s->con, m, s->mem, n, s->loc, s->mat, s->rhs, s->dtry);
    for (i = 0; i < n; ++i) {
        const psimp__lift_rf *q = &s->rf[s->mem[i]];
        if (q->n < 3.0) continue;
        if (sqrt(psimp__lift_rss(q, s->dtry + 3 * (size_t)s->mem[i]) / q->n) >
            1.5 * (q->rms_free > s->sigma ? q->rms_free : s->sigma) + 1e-3) {
            s->active[e] = 0;
            return 0;
        }
    }
    for (i = 0; i < n; ++i) {
        s->solved[s->mem[i]] = 1;
        for (a = 0; a < 3; ++a) s->d[3 * (size_t)s->mem[i] + a] = s->dtry[3 * (size_t)s->mem[i] + a];
    }
    return 1;
}

/* Refits the planes of the used labels (see above) into l->label_abc. */
static psimp_result psimp__lift_refit(const psimp_lift_input *in, const psimp__lift_cfg *cfg, const size_t *pt_off,
                                      const psimp_index *pt_ids, psimp_lift_labelling *l, void *ctx)
{
    psimp__lift_tmp t;
    psimp__lift_rfs s;
    size_t L = l->label_count, k, cap = 0, maxn, e, j;
    psimp_result r = PSIMP_OK;
    memset(&t, 0, sizeof t);
    memset(&s, 0, sizeof s);
    t.ctx = ctx;
    s.L = L;
    maxn = L < PSIMP__LIFT_RF_MAX ? L : PSIMP__LIFT_RF_MAX;
    s.rf = PSIMP__LIFT_TMP(&t, psimp__lift_rf, L, 1);
    s.le_off = PSIMP__LIFT_TMP(&t, size_t, L + 1, 1);
    s.mem = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    s.loc = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    s.lstamp = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    s.solved = PSIMP__LIFT_TMP(&t, unsigned char, L, 1);
    s.d = PSIMP__LIFT_TMP(&t, double, 3 * L, 1);
    s.dtry = PSIMP__LIFT_TMP(&t, double, 3 * L, 1);
    s.rhs = PSIMP__LIFT_TMP(&t, double, 3 * maxn, 0);
    s.mat = PSIMP__LIFT_TMP(&t, double, 9 * maxn * maxn, 0);
    if (!s.rf || !s.le_off || !s.mem || !s.loc || !s.lstamp || !s.solved || !s.d || !s.dtry || !s.rhs || !s.mat) {
        r = PSIMP_ERR_OUT_OF_MEMORY;
        goto done;
    }
    psimp__lift_rf_gather(in, cfg, pt_off, pt_ids, l, s.rf);
    { /* a plane of a few points fits them too well to judge a constraint by its own RMS */
        double rss = 0.0, dof = 0.0;
        for (k = 1; k < L; ++k)
            if (s.rf[k].n >= 10.0) { rss += s.rf[k].rms_free * s.rf[k].rms_free * s.rf[k].n; dof += s.rf[k].n - 3.0; }
        s.sigma = dof > 0.0 ? sqrt(rss / dof) : 0.0;
    }
    if ((r = psimp__lift_rf_constraints(in->partition, cfg, l, s.rf, ctx, &s.rc, &s.nrc, &cap)) != PSIMP_OK) goto done;
    s.ne = s.nrc / 2;
    s.order = PSIMP__LIFT_TMP(&t, psimp_index, s.ne, 0);
    s.estamp = PSIMP__LIFT_TMP(&t, psimp_index, s.ne, 0);
    s.active = PSIMP__LIFT_TMP(&t, unsigned char, s.ne, 1);
    s.con = PSIMP__LIFT_TMP(&t, psimp_index, s.nrc, 0);
    s.le = PSIMP__LIFT_TMP(&t, psimp_index, s.nrc, 0);
    if (!s.order || !s.estamp || !s.active || !s.con || !s.le) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (k = 0; k < L; ++k) s.lstamp[k] = PSIMP_NONE;
    for (e = 0; e < s.ne; ++e) {
        s.order[e] = (psimp_index)e;
        s.estamp[e] = PSIMP_NONE;
        s.le_off[s.rc[2 * e].k + 1]++;
        s.le_off[s.rc[2 * e].l + 1]++;
    }
    for (k = 0; k < L; ++k) s.le_off[k + 1] += s.le_off[k];
    for (k = 0; k < L; ++k) s.lstamp[k] = 0; /* fill cursors, reset below */
    for (e = 0; e < s.ne; ++e) {
        psimp_index a = s.rc[2 * e].k, b = s.rc[2 * e].l;
        s.le[s.le_off[a] + s.lstamp[a]++] = (psimp_index)e;
        s.le[s.le_off[b] + s.lstamp[b]++] = (psimp_index)e;
    }
    for (k = 0; k < L; ++k) s.lstamp[k] = PSIMP_NONE;
    if ((r = psimp__sort(ctx, s.order, s.ne, sizeof(psimp_index), psimp__lift_rc_cmp, s.rc)) != PSIMP_OK) goto done;
    for (j = 0; j < s.ne; ++j) psimp__lift_rf_try(&s, s.order[j]);
    for (k = 1; k < L; ++k) {
        double *abc = l->label_abc + 3 * k;
        const double *d = s.solved[k] ? s.d + 3 * k : s.rf[k].d;
        if (!s.solved[k] && s.rf[k].n < 3.0) continue;
        abc[0] += d[0];
        abc[1] += d[1];
        abc[2] += d[2] - d[0] * s.rf[k].cx - d[1] * s.rf[k].cy;
    }
done:
    psimp__free(ctx, s.rc, cap * sizeof(psimp__lift_rc));
    psimp__lift_tmp_free(&t);
    return r;
}

PSIMP_API psimp_result psimp_lift_label(const psimp_lift_input *in, const psimp_lift_options *opt,
                                        psimp_lift_labelling *out)
{
    psimp__lift_tmp t;
    psimp__lift_cfg cfg;
    psimp__lift_lab s;
    psimp__lift_pair_user pu;
    psimp_graphcut_problem prob;
    psimp_graphcut_options go;
    const psimp_partition *p;
    psimp_index *u_off = NULL, *u_lab = NULL, *e_nodes = NULL, *pt_ids = NULL, *alias = NULL;
    size_t *pt_off = NULL;
    double *u_cost = NULL, *e_w = NULL, *e_xy = NULL, gabc[3];
    size_t i, E = 0, L, F;
    psimp_result r;
    void *ctx = opt ? opt->alloc_ctx : NULL;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = ctx;
    if ((r = psimp__lift_validate_input(in)) != PSIMP_OK) return r;
    p = in->partition;
    F = p->face_count;
    L = in->plane_count + 1;
    psimp__lift_config(opt, &cfg);
    memset(&t, 0, sizeof t);
    t.ctx = ctx;
    memset(&s, 0, sizeof s);
    out->face_count = F;
    out->label_count = L;
    out->origin_x = p->frame.cx;
    out->origin_y = p->frame.cy;
    out->face_label = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, F, sizeof(psimp_index)));
    out->face_building = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, F, sizeof(psimp_index)));
    out->face_points = PSIMP__CAST(size_t *, psimp__alloc_array(ctx, F, sizeof(size_t)));
    out->label_abc = PSIMP__CAST(double *, psimp__alloc_array(ctx, L, 3 * sizeof(double)));
    out->label_usable = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, L, 1));
    if ((F && (!out->face_label || !out->face_building || !out->face_points)) || !out->label_abc || !out->label_usable) {
        r = PSIMP_ERR_OUT_OF_MEMORY;
        goto done;
    }
    if (psimp__lift_progress(opt, 0.0)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if (opt && opt->ground_mode == PSIMP_GROUND_FIXED) {
        if (!psimp__isfinite(opt->ground_z)) { r = PSIMP_ERR_NONFINITE; goto done; }
        gabc[0] = gabc[1] = 0.0;
        gabc[2] = opt->ground_z;
    } else if ((r = psimp__lift_fit_ground(&t, in, &cfg, gabc)) != PSIMP_OK) {
        goto done;
    }
    if (!(alias = PSIMP__LIFT_TMP(&t, psimp_index, L, 0))) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    if ((r = psimp__lift_labels(in, &cfg, gabc, out->label_abc, out->label_usable, alias, &t)) != PSIMP_OK) goto done;
    s.alias = alias;
    for (i = 0; i < L; ++i) out->usable_labels += out->label_usable[i];
    s.in = in; s.cfg = &cfg; s.usable = out->label_usable; s.label_count = L;
    if ((r = psimp__lift_bin(&t, in, &pt_off, &pt_ids, &out->assigned_points)) != PSIMP_OK) goto done;
    s.pt_off = pt_off;
    s.pt_ids = pt_ids;
    out->unassigned_points = in->point_count - out->assigned_points;
    for (i = 0; i < F; ++i) out->face_points[i] = s.pt_off[i + 1] - s.pt_off[i];
    if (psimp__lift_progress(opt, 0.3)) { r = PSIMP_ERR_CANCELLED; goto done; }
    s.stamp = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    s.cnt = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    s.touched = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    s.cvis = PSIMP__LIFT_TMP(&t, psimp_index, F, 0);
    s.queue = PSIMP__LIFT_TMP(&t, psimp_index, PSIMP__LIFT_REACH, 0);
    if (!s.stamp || !s.cnt || !s.touched || !s.cvis || !s.queue) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < L; ++i) s.stamp[i] = PSIMP_NONE;
    if ((r = psimp__lift_unaries(&t, &s, out->label_abc, &u_off, &u_lab, &u_cost, &out->candidate_entries)) != PSIMP_OK)
        goto done;
    if ((r = psimp__lift_edges(&t, in, &cfg, &e_nodes, &e_w, &e_xy, &E)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.5)) { r = PSIMP_ERR_CANCELLED; goto done; }
    memset(&prob, 0, sizeof prob);
    prob.node_count = F;
    prob.label_count = L;
    prob.edge_count = E;
    prob.unary_offsets = u_off;
    prob.unary_labels = u_lab;
    prob.unary_costs = u_cost;
    prob.unary_missing = HUGE_VAL;
    prob.edge_nodes = e_nodes;
    prob.edge_weights = e_w;
    pu.cap = cfg.cap; pu.abc = out->label_abc; pu.exy = e_xy; pu.w = e_w;
    prob.pairwise = psimp__lift_pairwise;
    prob.pairwise_user = &pu;
    go = psimp_graphcut_options_default();
    go.max_cycles = cfg.max_cycles;
    go.alloc_ctx = ctx;
    go.progress = opt ? opt->progress : NULL;
    go.progress_user = opt ? opt->progress_user : NULL;
    for (i = 0; i < F; ++i) out->face_label[i] = PSIMP_NONE;
    if (F > 0 &&
        (r = psimp_graphcut_expand(&prob, &go, out->face_label, &out->energy_before, &out->energy_after)) != PSIMP_OK)
        goto done;
    if (!(opt && opt->no_refit) && (r = psimp__lift_refit(in, &cfg, pt_off, pt_ids, out, ctx)) != PSIMP_OK) goto done;
    if ((r = psimp__lift_buildings(&t, p, out)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.7)) r = PSIMP_ERR_CANCELLED;
done:
    psimp__lift_tmp_free(&t);
    if (r != PSIMP_OK) psimp_lift_labelling_free(out);
    return r;
}

/* ---- the 2.5D mesh ---- */
typedef struct psimp__lift_station { psimp_index v, a, b; } psimp__lift_station; /* v: NONE at a crossing */
typedef struct psimp__lift_piece {
    psimp_index he, building;
    psimp__lift_station s[2];
    psimp_index link[2];   /* 2 * piece + end joined at s[i], or NONE */
} psimp__lift_piece;

typedef struct psimp__lift_mesher {
    const psimp_partition *p;
    const psimp_lift_labelling *l;
    psimp__lift_cfg cfg;
    void *ctx;
    psimp__lift_tmp t;
    size_t *vout_off; psimp_index *vout;  /* outgoing half-edges of each vertex */
    size_t *vz_off; psimp_index *vz_n, *vz_id; /* mesh vertices at each vertex, ascending z */
    psimp_index *vg;                      /* ground-height mesh vertex of each vertex, or NONE */
    psimp_index *he_vid;                  /* mesh vertex of (origin, label of the face) */
    psimp_index *cross;                   /* crossing vertex on the edge, or NONE */
    psimp_index *region_of, *rc, *out_b;  /* region growing scratch */
    double *pos; size_t pos_count, pos_cap;            /* 3 per mesh vertex, local */
    psimp_index *idx; size_t idx_count, idx_cap;       /* polygon vertex lists */
    psimp_index *pstart, *pgroup; size_t poly_count, poly_cap, pgroup_cap;
    psimp__lift_piece *pieces; size_t piece_count, piece_cap;
    size_t fallback;
    const char *note;
} psimp__lift_mesher;

static psimp_index psimp__lift_label_of(const psimp__lift_mesher *m, psimp_index f) { return m->l->face_label[f]; }
static const double *psimp__lift_abc(const psimp__lift_mesher *m, psimp_index lab) { return m->l->label_abc + 3 * (size_t)lab; }

static psimp_result psimp__lift_new_vertex(psimp__lift_mesher *m, double x, double y, double z, psimp_index *id)
{
    psimp_result r;
    if (m->pos_count >= PSIMP_NONE - 1) return PSIMP_ERR_TOO_LARGE;
    if ((r = psimp__grow(m->ctx, (void **)(void *)&m->pos, &m->pos_cap, 3 * (m->pos_count + 1), sizeof(double))) != PSIMP_OK)
        return r;
    m->pos[3 * m->pos_count] = x;
    m->pos[3 * m->pos_count + 1] = y;
    m->pos[3 * m->pos_count + 2] = z;
    *id = (psimp_index)m->pos_count++;
    return PSIMP_OK;
}

static psimp_result psimp__lift_poly_begin(psimp__lift_mesher *m, psimp_index group)
{
    psimp_result r;
    if ((r = PSIMP__GROW(m->ctx, m->pstart, m->poly_cap, m->poly_count + 1)) != PSIMP_OK) return r;
    if ((r = PSIMP__GROW(m->ctx, m->pgroup, m->pgroup_cap, m->poly_count + 1)) != PSIMP_OK) return r;
    m->pstart[m->poly_count] = (psimp_index)m->idx_count;
    m->pgroup[m->poly_count] = group;
    m->poly_count++;
    return PSIMP_OK;
}
/* Appends a vertex to the open polygon, skipping a repeat of the previous one. */
static psimp_result psimp__lift_poly_push(psimp__lift_mesher *m, psimp_index v)
{
    psimp_result r;
    if (v == PSIMP_NONE) return PSIMP_ERR_INTERNAL;
    if (m->idx_count > m->pstart[m->poly_count - 1] && m->idx[m->idx_count - 1] == v) return PSIMP_OK;
    if (m->idx_count >= PSIMP_NONE - 1) return PSIMP_ERR_TOO_LARGE;
    if ((r = PSIMP__GROW(m->ctx, m->idx, m->idx_cap, m->idx_count + 1)) != PSIMP_OK) return r;
    m->idx[m->idx_count++] = v;
    return PSIMP_OK;
}
/* Closes the open polygon: drops a wrap-around repeat; polygons under 3 vertices vanish. */
static void psimp__lift_poly_end(psimp__lift_mesher *m, int reverse)
{
    size_t s = m->pstart[m->poly_count - 1], n;
    while (m->idx_count - s > 1 && m->idx[m->idx_count - 1] == m->idx[s]) m->idx_count--;
    n = m->idx_count - s;
    if (n < 3) { m->idx_count = s; m->poly_count--; return; }
    if (reverse) {
        size_t i;
        for (i = 0; i < n / 2; ++i) {
            psimp_index x = m->idx[s + i];
            m->idx[s + i] = m->idx[s + n - 1 - i];
            m->idx[s + n - 1 - i] = x;
        }
    }
}

/* Group ids: 0 the ground cells, 3 b + 1 + (kind - 1) for building b. */
static psimp_index psimp__lift_group(psimp_index building, int kind)
{
    return building == PSIMP_NONE ? 0 : 3 * building + (psimp_index)kind;
}

typedef struct psimp__lift_zent { double z; psimp_index he; } psimp__lift_zent; /* he NONE: ground */

/* Mesh vertices at every partition vertex: one per cluster of heights within snap_z. */
static psimp_result psimp__lift_vertices(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t v, i, j, n, c0, V = p->vertex_count, H = p->halfedge_count;
    psimp__lift_zent ent[64];
    psimp__lift_zent *e = ent, *heap = NULL;
    size_t heap_n = 0;
    psimp_result r = PSIMP_OK;
    for (v = 0; v < V && r == PSIMP_OK; ++v) {
        size_t deg = m->vout_off[v + 1] - m->vout_off[v];
        double x, y;
        int building = 0;
        psimp__lift_vxy(p, (psimp_index)v, &x, &y);
        if (deg + 1 > 64 && deg + 1 > heap_n) {
            psimp__free(m->ctx, heap, heap_n * sizeof(*heap));
            heap_n = deg + 1;
            heap = PSIMP__CAST(psimp__lift_zent *, psimp__alloc_array(m->ctx, heap_n, sizeof(*heap)));
            if (!heap) { heap_n = 0; r = PSIMP_ERR_OUT_OF_MEMORY; break; }
        }
        e = deg + 1 > 64 ? heap : ent;
        n = 0;
        for (i = m->vout_off[v]; i < m->vout_off[v + 1]; ++i) {
            psimp_index h = m->vout[i], lab = psimp__lift_label_of(m, p->halfedges[h].face);
            e[n].z = psimp__lift_h(psimp__lift_abc(m, lab), x, y);
            e[n].he = h;
            if (lab != 0) building = 1;
            n++;
        }
        if (building) { e[n].z = psimp__lift_h(psimp__lift_abc(m, 0), x, y); e[n].he = PSIMP_NONE; n++; }
        for (i = 1; i < n; ++i) { /* insertion sort by z, then half-edge */
            psimp__lift_zent k = e[i];
            for (j = i; j > 0 && (e[j - 1].z > k.z || (e[j - 1].z == k.z && e[j - 1].he > k.he)); --j) e[j] = e[j - 1];
            e[j] = k;
        }
        m->vz_n[v] = 0;
        m->vg[v] = PSIMP_NONE;
        for (c0 = 0; c0 < n && r == PSIMP_OK; c0 = j) {
            psimp_index id;
            for (j = c0; j < n && e[j].z - e[c0].z <= m->cfg.snap; ++j) {}
            /* midrange: no plane of the cluster moves by more than snap_z / 2 */
            if ((r = psimp__lift_new_vertex(m, x, y, 0.5 * (e[c0].z + e[j - 1].z), &id)) != PSIMP_OK) break;
            m->vz_id[m->vz_off[v] + m->vz_n[v]++] = id;
            for (i = c0; i < j; ++i) {
                if (e[i].he == PSIMP_NONE) { m->vg[v] = id; continue; }
                m->he_vid[e[i].he] = id;
                if (psimp__lift_label_of(m, p->halfedges[e[i].he].face) == 0) m->vg[v] = id;
            }
        }
    }
    psimp__free(m->ctx, heap, heap_n * sizeof(*heap));
    (void)H;
    return r;
}

/* Sides of the edge of half-edge h: left label k, right label l (0 outside the box) and the mesh
 * vertices at its ends a, b. */
static void psimp__lift_sides(const psimp__lift_mesher *m, psimp_index h, psimp_index *k, psimp_index *l,
                              psimp__lift_station *sa, psimp__lift_station *sb)
{
    const psimp_partition *p = m->p;
    psimp_index nx = psimp__lift_next(p, h), tw = p->halfedges[h].twin;
    *k = psimp__lift_label_of(m, p->halfedges[h].face);
    sa->v = p->halfedges[h].origin;
    sb->v = p->halfedges[nx].origin;
    sa->a = m->he_vid[h];
    sb->a = m->he_vid[nx];
    if (tw != PSIMP_NONE) {
        *l = psimp__lift_label_of(m, p->halfedges[tw].face);
        sa->b = m->he_vid[psimp__lift_next(p, tw)];
        sb->b = m->he_vid[tw];
    } else {
        *l = 0;
        sa->b = m->vg[sa->v];
        sb->b = m->vg[sb->v];
    }
}

/* Crossing vertices where the two planes of an edge cross above its interior. */
static psimp_result psimp__lift_crossings(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t h;
    psimp_result r;
    for (h = 0; h < p->halfedge_count; ++h) m->cross[h] = PSIMP_NONE;
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_index k, l, tw = p->halfedges[h].twin, id;
        psimp__lift_station sa, sb;
        double xa, ya, xb, yb, da, db, tt, x, y;
        if (tw != PSIMP_NONE && tw < h) continue;
        psimp__lift_sides(m, (psimp_index)h, &k, &l, &sa, &sb);
        if (k == l || sa.a == sa.b || sb.a == sb.b) continue;
        psimp__lift_vxy(p, sa.v, &xa, &ya);
        psimp__lift_vxy(p, sb.v, &xb, &yb);
        da = psimp__lift_h(psimp__lift_abc(m, k), xa, ya) - psimp__lift_h(psimp__lift_abc(m, l), xa, ya);
        db = psimp__lift_h(psimp__lift_abc(m, k), xb, yb) - psimp__lift_h(psimp__lift_abc(m, l), xb, yb);
        if (!(da * db < 0.0)) continue;
        tt = da / (da - db);
        x = xa + tt * (xb - xa);
        y = ya + tt * (yb - ya);
        if ((r = psimp__lift_new_vertex(m, x, y, psimp__lift_h(psimp__lift_abc(m, k), x, y), &id)) != PSIMP_OK) return r;
        m->cross[h] = id;
        if (tw != PSIMP_NONE) m->cross[tw] = id;
    }
    return PSIMP_OK;
}

/* Region key of face f: its label (roofs and ground) or its building (footprints). */
static psimp_index psimp__lift_key(const psimp__lift_mesher *m, psimp_index f, int bottoms, int ground_on)
{
    psimp_index lab;
    if (bottoms) return m->l->face_building[f];
    lab = psimp__lift_label_of(m, f);
    return (lab == 0 && !ground_on) ? PSIMP_NONE : lab;
}

/* 1 when region r (a disk) stays a disk with face g added: the vertices of g already in r form
 * one run of g's cycle, not all of it, and the sides inside that run are all shared with r. */
static int psimp__lift_disk_ok(const psimp__lift_mesher *m, psimp_index g, psimp_index r)
{
    const psimp_partition *p = m->p;
    const psimp_partition_face *fc = &p->faces[g];
    psimp_index k, n = fc->count, runs = 0, in_count = 0, shared = 0;
    for (k = 0; k < n; ++k) {
        psimp_index h = fc->first + k, hn = fc->first + (k + 1) % n, hp = fc->first + (k + n - 1) % n;
        int in = m->rc[p->halfedges[h].origin] > 0, in_prev = m->rc[p->halfedges[hp].origin] > 0;
        int in_next = m->rc[p->halfedges[hn].origin] > 0;
        psimp_index tw = p->halfedges[h].twin;
        int sh = tw != PSIMP_NONE && m->region_of[p->halfedges[tw].face] == r;
        if (in) in_count++;
        if (in && !in_prev) runs++;
        if (sh) shared++;
        if (in && in_next && !sh) return 0;
    }
    return shared > 0 && runs == 1 && in_count < n;
}

static void psimp__lift_region_add(psimp__lift_mesher *m, psimp_index f, psimp_index r, int delta)
{
    const psimp_partition_face *fc = &m->p->faces[f];
    psimp_index k;
    if (delta > 0) m->region_of[f] = r;
    for (k = 0; k < fc->count; ++k) {
        psimp_index v = m->p->halfedges[fc->first + k].origin;
        m->rc[v] = (psimp_index)((int)m->rc[v] + delta);
    }
}

/* Appends the part of a region's boundary that half-edge h contributes. */
static psimp_result psimp__lift_emit_he(psimp__lift_mesher *m, psimp_index h, int bottoms)
{
    const psimp_partition *p = m->p;
    psimp_result r;
    psimp_index tw = p->halfedges[h].twin;
    if (bottoms) {
        if ((r = psimp__lift_poly_push(m, m->vg[p->halfedges[h].origin])) != PSIMP_OK) return r;
        if (m->cross[h] != PSIMP_NONE && (tw == PSIMP_NONE || psimp__lift_label_of(m, p->halfedges[tw].face) == 0))
            return psimp__lift_poly_push(m, m->cross[h]);
        return PSIMP_OK;
    }
    if ((r = psimp__lift_poly_push(m, m->he_vid[h])) != PSIMP_OK) return r;
    if (m->cross[h] != PSIMP_NONE) return psimp__lift_poly_push(m, m->cross[h]);
    return PSIMP_OK;
}

static psimp_index psimp__lift_region_group(const psimp__lift_mesher *m, psimp_index f, int bottoms)
{
    if (bottoms) return psimp__lift_group(m->l->face_building[f], PSIMP_SURFACE_GROUND);
    if (psimp__lift_label_of(m, f) == 0) return 0;
    return psimp__lift_group(m->l->face_building[f], PSIMP_SURFACE_ROOF);
}

/* Emits the region members[0..n) as one polygon, or cell by cell when its boundary is not one
 * loop. */
static psimp_result psimp__lift_region_emit(psimp__lift_mesher *m, const psimp_index *members, size_t n,
                                            psimp_index rid, int bottoms, psimp_index *bnd)
{
    const psimp_partition *p = m->p;
    size_t i, nb = 0, steps = 0;
    psimp_index k, h, start;
    psimp_result r = PSIMP_OK;
    int ok = 1;
    for (i = 0; i < n; ++i) {
        const psimp_partition_face *fc = &p->faces[members[i]];
        for (k = 0; k < fc->count; ++k) {
            psimp_index e = fc->first + k, tw = p->halfedges[e].twin, o = p->halfedges[e].origin;
            if (tw != PSIMP_NONE && m->region_of[p->halfedges[tw].face] == rid) continue;
            if (m->out_b[o] != PSIMP_NONE) ok = 0;
            else m->out_b[o] = e;
            bnd[nb++] = e;
        }
    }
    if (ok && nb >= 3) {
        start = h = bnd[0];
        if ((r = psimp__lift_poly_begin(m, psimp__lift_region_group(m, members[0], bottoms))) != PSIMP_OK) goto reset;
        do {
            if ((r = psimp__lift_emit_he(m, h, bottoms)) != PSIMP_OK) goto reset;
            h = m->out_b[p->halfedges[psimp__lift_next(p, h)].origin];
            steps++;
        } while (h != start && h != PSIMP_NONE && steps <= nb);
        if (h == start && steps == nb) {
            psimp__lift_poly_end(m, bottoms);
        } else { /* several loops: undo, then cell by cell */
            m->idx_count = m->pstart[--m->poly_count];
            ok = 0;
        }
    } else {
        ok = 0;
    }
    if (!ok) {
        if (m->fallback++ == 0) m->note = "a merged region had several boundary loops; its cells were emitted one by one";
        for (i = 0; i < n && r == PSIMP_OK; ++i) {
            const psimp_partition_face *fc = &p->faces[members[i]];
            if ((r = psimp__lift_poly_begin(m, psimp__lift_region_group(m, members[i], bottoms))) != PSIMP_OK) break;
            for (k = 0; k < fc->count && r == PSIMP_OK; ++k) r = psimp__lift_emit_he(m, fc->first + k, bottoms);
            if (r == PSIMP_OK) psimp__lift_poly_end(m, bottoms);
        }
    }
reset:
    for (i = 0; i < nb; ++i) m->out_b[p->halfedges[bnd[i]].origin] = PSIMP_NONE;
    return r;
}

/* Grows disk regions of equal key in face order and emits each as a polygon. */
static psimp_result psimp__lift_regions(psimp__lift_mesher *m, int bottoms, int ground_on, psimp_index *members,
                                        psimp_index *bnd)
{
    const psimp_partition *p = m->p;
    size_t f0, head, tail, i, F = p->face_count;
    psimp_index k;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < F; ++i) m->region_of[i] = PSIMP_NONE;
    for (f0 = 0; f0 < F && r == PSIMP_OK; ++f0) {
        psimp_index key = psimp__lift_key(m, (psimp_index)f0, bottoms, ground_on), rid = (psimp_index)f0;
        if (key == PSIMP_NONE || m->region_of[f0] != PSIMP_NONE) continue;
        members[0] = rid;
        head = 0;
        tail = 1;
        psimp__lift_region_add(m, rid, rid, 1);
        while (head < tail) {
            const psimp_partition_face *fc = &p->faces[members[head++]];
            for (k = 0; k < fc->count; ++k) {
                psimp_index tw = p->halfedges[fc->first + k].twin, g;
                if (tw == PSIMP_NONE) continue;
                g = p->halfedges[tw].face;
                if (m->region_of[g] != PSIMP_NONE || psimp__lift_key(m, g, bottoms, ground_on) != key) continue;
                if (!psimp__lift_disk_ok(m, g, rid)) continue;
                psimp__lift_region_add(m, g, rid, 1);
                members[tail++] = g;
            }
        }
        r = psimp__lift_region_emit(m, members, tail, rid, bottoms, bnd);
        for (i = 0; i < tail; ++i) psimp__lift_region_add(m, members[i], rid, -1);
    }
    return r;
}

static psimp_result psimp__lift_add_piece(psimp__lift_mesher *m, psimp_index h, psimp_index building,
                                          psimp__lift_station s0, psimp__lift_station s1)
{
    psimp__lift_piece *pc;
    psimp_result r;
    if (s0.a == s0.b && s1.a == s1.b) return PSIMP_OK; /* no height difference */
    if (m->piece_count >= PSIMP_NONE / 2 - 1) return PSIMP_ERR_TOO_LARGE;
    if ((r = PSIMP__GROW(m->ctx, m->pieces, m->piece_cap, m->piece_count + 1)) != PSIMP_OK) return r;
    pc = &m->pieces[m->piece_count++];
    pc->he = h;
    pc->building = building;
    pc->s[0] = s0;
    pc->s[1] = s1;
    pc->link[0] = pc->link[1] = PSIMP_NONE;
    return PSIMP_OK;
}

/* Wall pieces: one per edge with a height difference, two when the planes cross above it. */
static psimp_result psimp__lift_pieces(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t h;
    psimp_result r = PSIMP_OK;
    for (h = 0; h < p->halfedge_count && r == PSIMP_OK; ++h) {
        psimp_index k, l, tw = p->halfedges[h].twin, b;
        psimp__lift_station sa, sb, sc;
        if (tw != PSIMP_NONE && tw < h) continue;
        psimp__lift_sides(m, (psimp_index)h, &k, &l, &sa, &sb);
        if (k == l) continue;
        b = k != 0 ? m->l->face_building[p->halfedges[h].face] : m->l->face_building[p->halfedges[tw].face];
        if (m->cross[h] == PSIMP_NONE) {
            r = psimp__lift_add_piece(m, (psimp_index)h, b, sa, sb);
        } else {
            sc.v = PSIMP_NONE;
            sc.a = sc.b = m->cross[h];
            r = psimp__lift_add_piece(m, (psimp_index)h, b, sa, sc);
            if (r == PSIMP_OK) r = psimp__lift_add_piece(m, (psimp_index)h, b, sc, sb);
        }
    }
    return r;
}

/* 1 when piece ends sp and sq (same_dir: one ends where the other starts) continue each other
 * at their vertex: the same vertical side, or one side shared and the higher side on the same
 * side of the line (the roof above a straight facade steps, or the roof below a step wall
 * does): the union is one planar polygon whose top or bottom climbs there. */
static int psimp__lift_joinable(const psimp__lift_mesher *m, const psimp__lift_station *sp,
                                const psimp__lift_station *sq, int same_dir)
{
    psimp_index qa = same_dir ? sq->a : sq->b, qb = same_dir ? sq->b : sq->a; /* in sp's orientation */
    double za = m->pos[3 * (size_t)sp->a + 2], zb = m->pos[3 * (size_t)sp->b + 2];
    double wa = m->pos[3 * (size_t)qa + 2], wb = m->pos[3 * (size_t)qb + 2];
    if (sp->a == qa && sp->b == qb) return 1;
    if ((za > zb) != (wa > wb)) return 0;
    return sp->a == qa || sp->b == qb;
}

/* Joins two pieces at vertex v when they are the only piece ends on one line there with a
 * vertical side, and continue each other (psimp__lift_joinable). */
static psimp_result psimp__lift_link_pieces(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t V = p->vertex_count, i, j, k, v;
    int e;
    size_t *off = PSIMP__LIFT_TMP(&m->t, size_t, V + 1, 1);
    psimp_index *ends = PSIMP__LIFT_TMP(&m->t, psimp_index, 2 * m->piece_count, 0), *fill = m->rc;
    if (!off || !ends) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < m->piece_count; ++i)
        for (e = 0; e < 2; ++e) {
            const psimp__lift_station *s = &m->pieces[i].s[e];
            if (s->v != PSIMP_NONE && s->a != s->b) off[s->v + 1]++;
        }
    for (v = 0; v < V; ++v) { off[v + 1] += off[v]; fill[v] = 0; }
    for (i = 0; i < m->piece_count; ++i)
        for (e = 0; e < 2; ++e) {
            const psimp__lift_station *s = &m->pieces[i].s[e];
            if (s->v != PSIMP_NONE && s->a != s->b) ends[off[s->v] + fill[s->v]++] = (psimp_index)(2 * i + (size_t)e);
        }
    for (v = 0; v < V; ++v) {
        fill[v] = 0; /* region scratch, restored */
        for (i = off[v]; i < off[v + 1]; ++i)
            for (j = i + 1; j < off[v + 1]; ++j) {
                psimp__lift_piece *P = &m->pieces[ends[i] / 2], *Q = &m->pieces[ends[j] / 2];
                int ep = (int)(ends[i] % 2), eq = (int)(ends[j] % 2), others = 0;
                psimp_index line = p->halfedges[P->he].line;
                if (P == Q || line != p->halfedges[Q->he].line) continue;
                for (k = off[v]; k < off[v + 1]; ++k)
                    if (k != i && k != j && p->halfedges[m->pieces[ends[k] / 2].he].line == line) others = 1;
                if (others || !psimp__lift_joinable(m, &P->s[ep], &Q->s[eq], ep != eq)) continue;
                P->link[ep] = ends[j];
                Q->link[eq] = ends[i];
            }
    }
    return PSIMP_OK;
}

/* Pushes the mesh vertices at partition vertex v strictly between heights of ids lo and hi, in
 * the order from lo to hi. */
static psimp_result psimp__lift_vertical(psimp__lift_mesher *m, psimp_index v, psimp_index from, psimp_index to)
{
    const psimp_index *ids;
    size_t n, i, a, b;
    psimp_result r = PSIMP_OK;
    if (v == PSIMP_NONE || from == to) return PSIMP_OK;
    ids = m->vz_id + m->vz_off[v];
    n = m->vz_n[v];
    a = b = n;
    for (i = 0; i < n; ++i) {
        if (ids[i] == from) a = i;
        if (ids[i] == to) b = i;
    }
    if (a == n || b == n) return PSIMP_OK;
    if (a < b) for (i = a + 1; i < b && r == PSIMP_OK; ++i) r = psimp__lift_poly_push(m, ids[i]);
    else for (i = a; i > b + 1 && r == PSIMP_OK; --i) r = psimp__lift_poly_push(m, ids[i - 1]);
    return r;
}

/* The station of end `end` of piece P, in the orientation of a walk that enters P by end e
 * (sides swapped when the walk runs the piece backwards). */
static psimp__lift_station psimp__lift_station_at(const psimp__lift_piece *P, int end, int e)
{
    psimp__lift_station s = P->s[end];
    if (e) { s.a = P->s[end].b; s.b = P->s[end].a; }
    return s;
}

/* Pushes the sides of stations st[0..n) (side 0: the b sides forward, 1: the a sides backward),
 * with the vertical run between two consecutive stations at one vertex (a step in the chain). */
static psimp_result psimp__lift_wall_side(psimp__lift_mesher *m, const psimp__lift_station *st, size_t n, int top)
{
    psimp_result r = PSIMP_OK;
    size_t j;
    for (j = 0; j < n && r == PSIMP_OK; ++j) {
        const psimp__lift_station *s = top ? &st[n - 1 - j] : &st[j], *t;
        r = psimp__lift_poly_push(m, top ? s->a : s->b);
        if (r != PSIMP_OK || j + 1 >= n) break;
        t = top ? &st[n - 2 - j] : &st[j + 1];
        if (s->v != PSIMP_NONE && s->v == t->v) r = top ? psimp__lift_vertical(m, s->v, s->a, t->a) : psimp__lift_vertical(m, s->v, s->b, t->b);
    }
    return r;
}

/* Emits the chained wall polygons. st: scratch of 2 piece_count + 2 stations. */
static psimp_result psimp__lift_walls(psimp__lift_mesher *m)
{
    size_t i, n, j, pass;
    psimp_result r = PSIMP_OK;
    unsigned char *seen = PSIMP__LIFT_TMP(&m->t, unsigned char, m->piece_count, 1);
    psimp__lift_station *st = PSIMP__LIFT_TMP(&m->t, psimp__lift_station, 2 * m->piece_count + 2, 0);
    if (!seen || !st) return PSIMP_ERR_OUT_OF_MEMORY;
    for (pass = 0; pass < 2; ++pass) /* chain ends first, then whatever is left (cycles) */
    for (i = 0; i < m->piece_count && r == PSIMP_OK; ++i) {
        size_t cur = i;
        int e, hi_left = 1;
        psimp_index building = m->pieces[i].building;
        if (seen[i]) continue;
        if (pass == 0 && m->pieces[i].link[0] != PSIMP_NONE && m->pieces[i].link[1] != PSIMP_NONE) continue;
        e = m->pieces[i].link[0] == PSIMP_NONE ? 0 : (m->pieces[i].link[1] == PSIMP_NONE ? 1 : 0);
        n = 0;
        for (;;) { /* walk the chain from end e of piece cur */
            const psimp__lift_piece *P = &m->pieces[cur];
            psimp__lift_station s = psimp__lift_station_at(P, e, e);
            psimp_index nx;
            seen[cur] = 1;
            if (n == 0 || st[n - 1].a != s.a || st[n - 1].b != s.b) st[n++] = s; /* a step: both */
            st[n++] = psimp__lift_station_at(P, 1 - e, e);
            nx = P->link[1 - e];
            if (nx == PSIMP_NONE || seen[nx / 2] || n > 2 * m->piece_count) break;
            cur = nx / 2;
            e = (int)(nx % 2);
        }
        for (j = 0; j < n; ++j)
            if (st[j].a != st[j].b) { hi_left = m->pos[3 * (size_t)st[j].a + 2] > m->pos[3 * (size_t)st[j].b + 2]; break; }
        if (!hi_left) { /* walk it the other way: the higher side is then on the left */
            for (j = 0; j < n / 2; ++j) { psimp__lift_station x = st[j]; st[j] = st[n - 1 - j]; st[n - 1 - j] = x; }
            for (j = 0; j < n; ++j) { psimp_index x = st[j].a; st[j].a = st[j].b; st[j].b = x; }
        }
        /* outward normal to the right, towards the lower side: bottom forward, top back */
        if ((r = psimp__lift_poly_begin(m, psimp__lift_group(building, PSIMP_SURFACE_WALL))) != PSIMP_OK) break;
        r = psimp__lift_wall_side(m, st, n, 0);
        if (r == PSIMP_OK) r = psimp__lift_vertical(m, st[n - 1].v, st[n - 1].b, st[n - 1].a);
        if (r == PSIMP_OK) r = psimp__lift_wall_side(m, st, n, 1);
        if (r == PSIMP_OK) r = psimp__lift_vertical(m, st[0].v, st[0].a, st[0].b);
        if (r == PSIMP_OK) psimp__lift_poly_end(m, 0);
    }
    return r;
}


/* 1 when u lies on the segment a-b (3D) within 1e-6 m, strictly between its ends. */
static int psimp__lift_collinear(const double *a, const double *u, const double *b)
{
    double e[3], w[3], c[3], ee, we;
    int i;
    for (i = 0; i < 3; ++i) { e[i] = b[i] - a[i]; w[i] = u[i] - a[i]; }
    c[0] = e[1] * w[2] - e[2] * w[1];
    c[1] = e[2] * w[0] - e[0] * w[2];
    c[2] = e[0] * w[1] - e[1] * w[0];
    ee = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    we = e[0] * w[0] + e[1] * w[1] + e[2] * w[2];
    if (!(ee > 0.0) || !(we > 0.0) || !(we < ee)) return 0;
    return c[0] * c[0] + c[1] * c[1] + c[2] * c[2] <= 1e-12 * ee;
}

static void psimp__lift_group_name(char *dst, psimp_index building, int kind)
{
    static const char *const kinds[4] = {"", "roof", "wall", "ground"};
    char digits[16];
    size_t n = 0, k = 0;
    psimp_index b = building;
    if (building == PSIMP_NONE) { memcpy(dst, "ground", 7); return; }
    do { digits[n++] = (char)('0' + b % 10); b /= 10; } while (b && n < sizeof digits);
    memcpy(dst, "building_", 9); k = 9;
    while (n) dst[k++] = digits[--n];
    dst[k++] = '_';
    memcpy(dst + k, kinds[kind], strlen(kinds[kind]) + 1);
}

static int psimp__lift_cmp_x(const void *a, const void *b, void *ctx)
{
    const double *pos = PSIMP__CAST(const double *, ctx);
    psimp_index i = *(const psimp_index *)a, j = *(const psimp_index *)b;
    double x = pos[3 * (size_t)i], y = pos[3 * (size_t)j];
    if (x != y) return x < y ? -1 : 1;
    return (i > j) - (i < j);
}

/* Squared norm of the Newell vector (4 area^2) of a polygon of mesh vertices. */
static double psimp__lift_poly_area2(const psimp__lift_mesher *m, const psimp_index *ids, size_t n)
{
    double N[3] = {0.0, 0.0, 0.0};
    const double *o = m->pos + 3 * (size_t)ids[0];
    size_t i;
    for (i = 0; i < n; ++i) {
        const double *p = m->pos + 3 * (size_t)ids[i], *q = m->pos + 3 * (size_t)ids[(i + 1) % n];
        N[0] += (p[1] - q[1]) * (p[2] - o[2] + q[2] - o[2]);
        N[1] += (p[2] - q[2]) * (p[0] - o[0] + q[0] - o[0]);
        N[2] += (p[0] - q[0]) * (p[1] - o[1] + q[1] - o[1]);
    }
    return N[0] * N[0] + N[1] * N[1] + N[2] * N[2];
}

/* Welds mesh vertices closer than 1e-6 m (partitions may hold vertices that close: a zero-length
 * side), then cleans every polygon: no repeated neighbours, no spikes a-b-a, at least 3 corners.
 * Polygons are rewritten in place. */
static psimp_result psimp__lift_weld(psimp__lift_mesher *m)
{
    size_t V = m->pos_count, i, j, P = m->poly_count, nf = 0, ni = 0;
    const double tol = 1e-6;
    psimp_index *ord = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 0), *rep = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 0);
    psimp_result r;
    if (!ord || !rep) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < V; ++i) { ord[i] = (psimp_index)i; rep[i] = (psimp_index)i; }
    if ((r = psimp__sort(m->ctx, ord, V, sizeof(psimp_index), psimp__lift_cmp_x, m->pos)) != PSIMP_OK) return r;
    for (i = 0; i < V; ++i) {
        const double *a = m->pos + 3 * (size_t)ord[i];
        for (j = i + 1; j < V && m->pos[3 * (size_t)ord[j]] - a[0] <= tol; ++j) {
            const double *b = m->pos + 3 * (size_t)ord[j];
            if (rep[ord[j]] != ord[j] || fabs(b[1] - a[1]) > tol || fabs(b[2] - a[2]) > tol) continue;
            rep[ord[j]] = rep[ord[i]];
        }
    }
    /* clean every polygon (this also drops polygons collapsed without any weld) */
    m->pstart[P] = (psimp_index)m->idx_count;
    for (i = 0; i < P; ++i) {
        size_t s = m->pstart[i], e = m->pstart[i + 1], start = ni, n, guard;
        for (j = s; j < e; ++j) {
            psimp_index v = rep[m->idx[j]];
            if (ni > start && m->idx[ni - 1] == v) continue;
            m->idx[ni++] = v;
        }
        for (guard = 0; guard < e - s; ++guard) { /* wrap repeats and spikes */
            n = ni - start;
            if (n >= 2 && m->idx[ni - 1] == m->idx[start]) { ni--; continue; }
            for (j = 0; n >= 3 && j < n; ++j)
                if (m->idx[start + (j + n - 1) % n] == m->idx[start + (j + 1) % n]) break;
            if (n < 3 || j == n) break;
            { /* drop corner j and its successor */
                size_t a = start + j, b = start + (j + 1) % n, k, w = start;
                for (k = start; k < ni; ++k)
                    if (k != a && k != b) m->idx[w++] = m->idx[k];
                ni = w;
            }
        }
        if (ni - start < 3 || psimp__lift_poly_area2(m, m->idx + start, ni - start) < 1e-24) {
            ni = start; /* collapsed onto a line: its sides cancel out */
            continue;
        }
        m->pstart[nf] = (psimp_index)start;
        m->pgroup[nf] = m->pgroup[i];
        nf++;
    }
    m->poly_count = nf;
    m->idx_count = ni;
    return PSIMP_OK;
}

/* Splits every polygon that visits a vertex twice (a pinch, possible after welding on partitions
 * with near-coincident vertices) into simple loops; each loop keeps the group and the edges, so
 * edge pairing is unchanged. Loops of (almost) no area are dropped. */
static psimp_result psimp__lift_split_pinches(psimp__lift_mesher *m)
{
    size_t P = m->poly_count, N = m->idx_count, i, j, k, maxn = 3, cap_i = 0, cap_s = 0, cap_g = 0, ni = 0, np = 0, wn;
    psimp_index *mark = PSIMP__LIFT_TMP(&m->t, psimp_index, m->pos_count, 0), *work, *nidx = NULL, *nst = NULL, *ngr = NULL;
    psimp_result r = PSIMP_OK;
    if (!mark) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < m->pos_count; ++i) mark[i] = PSIMP_NONE;
    m->pstart[P] = (psimp_index)N;
    for (i = 0; i < P; ++i) if (m->pstart[i + 1] - m->pstart[i] > maxn) maxn = m->pstart[i + 1] - m->pstart[i];
    if (!(work = PSIMP__LIFT_TMP(&m->t, psimp_index, maxn, 0))) return PSIMP_ERR_OUT_OF_MEMORY;
    if ((r = PSIMP__GROW(m->ctx, nidx, cap_i, N + 1)) != PSIMP_OK) goto fail;
    for (i = 0; i < P && r == PSIMP_OK; ++i) {
        wn = m->pstart[i + 1] - m->pstart[i];
        memcpy(work, m->idx + m->pstart[i], wn * sizeof(psimp_index));
        for (;;) { /* cut off the first loop between two visits of one vertex, until none is left */
            size_t a = wn, b = wn, len, start;
            for (j = 0; j < wn; ++j) {
                if (mark[work[j]] != PSIMP_NONE) { a = mark[work[j]]; b = j; break; }
                mark[work[j]] = (psimp_index)j;
            }
            for (k = 0; k < (b < wn ? b : wn); ++k) mark[work[k]] = PSIMP_NONE;
            start = a < wn ? a : 0;
            len = a < wn ? b - a : wn;
            if (len >= 3 && psimp__lift_poly_area2(m, work + start, len) >= 1e-24) {
                if ((r = PSIMP__GROW(m->ctx, nst, cap_s, np + 2)) != PSIMP_OK) break;
                if ((r = PSIMP__GROW(m->ctx, ngr, cap_g, np + 1)) != PSIMP_OK) break;
                nst[np] = (psimp_index)ni;
                ngr[np++] = m->pgroup[i];
                memcpy(nidx + ni, work + start, len * sizeof(psimp_index));
                ni += len;
            }
            if (a == wn) break;
            memmove(work + a, work + b, (wn - b) * sizeof(psimp_index));
            wn -= b - a;
        }
    }
    if (r != PSIMP_OK) goto fail;
    if ((r = PSIMP__GROW(m->ctx, nst, cap_s, np + 1)) != PSIMP_OK) goto fail;
    psimp__free(m->ctx, m->idx, m->idx_cap * sizeof(psimp_index));
    psimp__free(m->ctx, m->pstart, m->poly_cap * sizeof(psimp_index));
    psimp__free(m->ctx, m->pgroup, m->pgroup_cap * sizeof(psimp_index));
    m->idx = nidx; m->idx_cap = cap_i; m->idx_count = ni;
    m->pstart = nst; m->poly_cap = cap_s; m->poly_count = np;
    m->pgroup = ngr; m->pgroup_cap = cap_g;
    m->pstart[np] = (psimp_index)ni;
    return PSIMP_OK;
fail:
    psimp__free(m->ctx, nidx, cap_i * sizeof(psimp_index));
    psimp__free(m->ctx, nst, cap_s * sizeof(psimp_index));
    psimp__free(m->ctx, ngr, cap_g * sizeof(psimp_index));
    return r;
}

/* Drops removable vertices (degree 2 and collinear in every face using them), unused vertices
 * and groups, and writes the mesh in world coordinates. */
static psimp_result psimp__lift_finish(psimp__lift_mesher *m, psimp_mesh *out, psimp_lift_report *rep)
{
    size_t P = m->poly_count, N = m->idx_count, V = m->pos_count, i, j, nk = 0, G, nv = 0, nf = 0, ni = 0, ng = 0;
    uint64_t *keys = PSIMP__LIFT_TMP(&m->t, uint64_t, N, 0);
    psimp_index *deg = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 1), *vmap = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 0);
    unsigned char *rem = PSIMP__LIFT_TMP(&m->t, unsigned char, V, 0);
    psimp_index *gmap;
    psimp_result r;
    void *ctx = m->ctx;
    G = 3 * m->l->building_count + 1;
    gmap = PSIMP__LIFT_TMP(&m->t, psimp_index, G, 0);
    if (!keys || !deg || !vmap || !rem || !gmap) return PSIMP_ERR_OUT_OF_MEMORY;
    if ((r = PSIMP__GROW(ctx, m->pstart, m->poly_cap, P + 1)) != PSIMP_OK) return r;
    if ((r = psimp__lift_weld(m)) != PSIMP_OK) return r;
    if ((r = psimp__lift_split_pinches(m)) != PSIMP_OK) return r;
    P = m->poly_count;
    N = m->idx_count;
    m->pstart[P] = (psimp_index)N;
    for (i = 0; i < P; ++i)
        for (j = m->pstart[i]; j < m->pstart[i + 1]; ++j) {
            uint64_t u = m->idx[j], v = m->idx[j + 1 < m->pstart[i + 1] ? j + 1 : m->pstart[i]];
            keys[nk++] = u < v ? (u << 32 | v) : (v << 32 | u);
        }
    if ((r = psimp__sort_u64(ctx, keys, nk, sizeof(uint64_t))) != PSIMP_OK) return r;
    for (i = 0; i < nk; ++i)
        if (i == 0 || keys[i] != keys[i - 1]) { deg[keys[i] >> 32]++; deg[keys[i] & 0xFFFFFFFFu]++; }
    for (i = 0; i < V; ++i) { rem[i] = deg[i] == 2; vmap[i] = PSIMP_NONE; }
    for (i = 0; i < P; ++i) {
        size_t s = m->pstart[i], n = m->pstart[i + 1] - s;
        for (j = 0; j < n; ++j) {
            psimp_index u = m->idx[s + j], a = m->idx[s + (j + n - 1) % n], b = m->idx[s + (j + 1) % n];
            if (rem[u] && !psimp__lift_collinear(m->pos + 3 * (size_t)a, m->pos + 3 * (size_t)u, m->pos + 3 * (size_t)b))
                rem[u] = 0;
        }
    }
    for (i = 0; i < G; ++i) gmap[i] = PSIMP_NONE;
    for (i = 0; i < P; ++i) { /* compact in place */
        size_t s = m->pstart[i], e = m->pstart[i + 1], start = ni;
        for (j = s; j < e; ++j)
            if (!rem[m->idx[j]]) m->idx[ni++] = m->idx[j];
        if (ni - start < 3) { ni = start; continue; }
        m->pstart[nf] = (psimp_index)start;
        m->pgroup[nf] = m->pgroup[i];
        gmap[m->pgroup[i]] = 0;
        nf++;
    }
    m->pstart[nf] = (psimp_index)ni;
    for (i = 0; i < G; ++i) /* groups in id order: ground, then roof, wall, ground of each building */
        if (gmap[i] != PSIMP_NONE) gmap[i] = (psimp_index)ng++;
    for (i = 0; i < ni; ++i)
        if (vmap[m->idx[i]] == PSIMP_NONE) vmap[m->idx[i]] = (psimp_index)nv++;
    out->positions = PSIMP__CAST(double *, psimp__alloc_array(ctx, nv, 3 * sizeof(double)));
    out->face_offsets = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, nf + 1, sizeof(psimp_index)));
    out->face_indices = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, ni, sizeof(psimp_index)));
    out->face_group = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, nf, sizeof(psimp_index)));
    out->groups = PSIMP__CAST(psimp_mesh_group *, psimp__calloc_array(ctx, ng, sizeof(psimp_mesh_group)));
    if ((nv && !out->positions) || !out->face_offsets || (ni && !out->face_indices) || (nf && !out->face_group) ||
        (ng && !out->groups)) {
        r = PSIMP_ERR_OUT_OF_MEMORY;
        goto fail;
    }
    for (i = 0; i < V; ++i)
        if (vmap[i] != PSIMP_NONE) {
            double *q = out->positions + 3 * (size_t)vmap[i];
            q[0] = m->pos[3 * i] + m->l->origin_x;
            q[1] = m->pos[3 * i + 1] + m->l->origin_y;
            q[2] = m->pos[3 * i + 2];
        }
    { /* faces sorted by group (stable), so that each group is one run in OBJ files */
        size_t *gcount = PSIMP__LIFT_TMP(&m->t, size_t, ng + 1, 1), k = 0, g;
        psimp_index *fo = PSIMP__LIFT_TMP(&m->t, psimp_index, nf, 0);
        if (!gcount || !fo) { r = PSIMP_ERR_OUT_OF_MEMORY; goto fail; }
        for (i = 0; i < nf; ++i) gcount[gmap[m->pgroup[i]] + 1]++;
        for (g = 0; g < ng; ++g) gcount[g + 1] += gcount[g];
        for (i = 0; i < nf; ++i) fo[gcount[gmap[m->pgroup[i]]]++] = (psimp_index)i;
        for (i = 0; i < nf; ++i) {
            size_t f = fo[i];
            out->face_offsets[i] = (psimp_index)k;
            for (j = m->pstart[f]; j < m->pstart[f + 1]; ++j) out->face_indices[k++] = vmap[m->idx[j]];
            fo[i] = m->pgroup[f]; /* now the raw group of output face i */
        }
        out->face_offsets[nf] = (psimp_index)ni;
        for (i = 0; i < nf; ++i) m->pgroup[i] = fo[i];
    }
    for (i = 0; i < G; ++i) {
        psimp_mesh_group *g;
        int kind = i == 0 ? PSIMP_SURFACE_GROUND : (int)((i - 1) % 3) + 1;
        psimp_index b = i == 0 ? PSIMP_NONE : (psimp_index)((i - 1) / 3);
        if (gmap[i] == PSIMP_NONE) continue;
        g = &out->groups[gmap[i]];
        psimp__lift_group_name(g->name, b, kind);
        g->kind = kind;
        g->building = b;
    }
    for (i = 0; i < nf; ++i) {
        int kind = out->groups[gmap[m->pgroup[i]]].kind;
        out->face_group[i] = gmap[m->pgroup[i]];
        if (!rep) continue;
        if (kind == PSIMP_SURFACE_ROOF) rep->roof_faces++;
        else if (kind == PSIMP_SURFACE_WALL) rep->wall_faces++;
        else rep->ground_faces++;
    }
    out->vertex_count = nv;
    out->face_count = nf;
    out->group_count = ng;
    return PSIMP_OK;
fail:
    psimp__free(ctx, out->positions, nv * 3 * sizeof(double));
    psimp__free(ctx, out->face_offsets, (nf + 1) * sizeof(psimp_index));
    psimp__free(ctx, out->face_indices, ni * sizeof(psimp_index));
    psimp__free(ctx, out->face_group, nf * sizeof(psimp_index));
    psimp__free(ctx, out->groups, ng * sizeof(psimp_mesh_group));
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = ctx;
    return r;
}

static psimp_result psimp__lift_check_labelling(const psimp_partition *p, const psimp_lift_labelling *l)
{
    size_t f;
    if (!l || l->face_count != p->face_count || l->label_count == 0 || !l->label_abc ||
        (p->face_count && (!l->face_label || !l->face_building)))
        return PSIMP_ERR_INVALID_ARGUMENT;
    if (l->building_count >= PSIMP_NONE / 4) return PSIMP_ERR_TOO_LARGE;
    for (f = 0; f < p->face_count; ++f) {
        psimp_index lab = l->face_label[f], b = l->face_building[f];
        if (lab >= l->label_count || (lab == 0) != (b == PSIMP_NONE) || (b != PSIMP_NONE && b >= l->building_count))
            return PSIMP_ERR_INVALID_ARGUMENT;
    }
    for (f = 0; f < 3 * l->label_count; ++f)
        if (!psimp__isfinite(l->label_abc[f])) return PSIMP_ERR_NONFINITE;
    return PSIMP_OK;
}

static psimp_result psimp__lift_mesher_alloc(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t V = p->vertex_count, H = p->halfedge_count, F = p->face_count, h, v;
    psimp__lift_tmp *t = &m->t;
    m->vout_off = PSIMP__LIFT_TMP(t, size_t, V + 1, 1);
    m->vout = PSIMP__LIFT_TMP(t, psimp_index, H, 0);
    m->vz_off = PSIMP__LIFT_TMP(t, size_t, V + 1, 1);
    m->vz_n = PSIMP__LIFT_TMP(t, psimp_index, V, 1);
    m->vz_id = PSIMP__LIFT_TMP(t, psimp_index, H + V, 0);
    m->vg = PSIMP__LIFT_TMP(t, psimp_index, V, 0);
    m->he_vid = PSIMP__LIFT_TMP(t, psimp_index, H, 0);
    m->cross = PSIMP__LIFT_TMP(t, psimp_index, H, 0);
    m->region_of = PSIMP__LIFT_TMP(t, psimp_index, F, 0);
    m->rc = PSIMP__LIFT_TMP(t, psimp_index, V, 1);
    m->out_b = PSIMP__LIFT_TMP(t, psimp_index, V, 0);
    if (!m->vout_off || !m->vout || !m->vz_off || !m->vz_n || !m->vz_id || !m->vg || !m->he_vid || !m->cross ||
        !m->region_of || !m->rc || !m->out_b)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < H; ++h) { m->vout_off[p->halfedges[h].origin + 1]++; m->he_vid[h] = PSIMP_NONE; }
    for (v = 0; v < V; ++v) {
        m->vz_off[v + 1] = m->vz_off[v] + m->vout_off[v + 1] + 1;
        m->vout_off[v + 1] += m->vout_off[v];
        m->out_b[v] = PSIMP_NONE;
    }
    for (h = 0; h < H; ++h) { /* fill, using vz_n as the cursor, then reset it */
        v = p->halfedges[h].origin;
        m->vout[m->vout_off[v] + m->vz_n[v]++] = (psimp_index)h;
    }
    for (v = 0; v < V; ++v) m->vz_n[v] = 0;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_lift_mesh(const psimp_partition *p, const psimp_lift_labelling *l,
                                       const psimp_lift_options *opt, psimp_mesh *out, psimp_lift_report *rep)
{
    psimp__lift_mesher m;
    psimp_index *members, *bnd;
    psimp_result r;
    int ground_on = !(opt && opt->no_ground), bottoms_on = !(opt && opt->no_bottoms);
    void *ctx = opt ? opt->alloc_ctx : NULL;
    size_t f;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = ctx;
    if (rep) memset(rep, 0, sizeof(*rep));
    if ((r = psimp__lift_check_partition(p)) != PSIMP_OK) return r;
    if ((r = psimp__lift_check_labelling(p, l)) != PSIMP_OK) return r;
    memset(&m, 0, sizeof m);
    m.p = p;
    m.l = l;
    m.ctx = ctx;
    m.t.ctx = ctx;
    psimp__lift_config(opt, &m.cfg);
    if ((r = psimp__lift_mesher_alloc(&m)) != PSIMP_OK) goto done;
    members = PSIMP__LIFT_TMP(&m.t, psimp_index, p->face_count, 0);
    bnd = PSIMP__LIFT_TMP(&m.t, psimp_index, p->halfedge_count, 0);
    if (!members || !bnd) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    if ((r = psimp__lift_vertices(&m)) != PSIMP_OK) goto done;
    if ((r = psimp__lift_crossings(&m)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.75)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if ((r = psimp__lift_regions(&m, 0, ground_on, members, bnd)) != PSIMP_OK) goto done;
    if (bottoms_on && (r = psimp__lift_regions(&m, 1, 0, members, bnd)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.85)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if ((r = psimp__lift_pieces(&m)) != PSIMP_OK) goto done;
    if ((r = psimp__lift_link_pieces(&m)) != PSIMP_OK) goto done;
    if ((r = psimp__lift_walls(&m)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.95)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if ((r = psimp__lift_finish(&m, out, rep)) != PSIMP_OK) goto done;
    if (rep) {
        unsigned char *used = PSIMP__LIFT_TMP(&m.t, unsigned char, l->label_count, 1);
        if (!used) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
        for (f = 0; f < p->face_count; ++f) used[l->face_label[f]] = 1;
        for (f = 0; f < l->label_count; ++f) rep->labels_used += used[f];
        rep->cells = p->face_count;
        rep->labels = l->usable_labels;
        rep->buildings = l->building_count;
        rep->faces = out->face_count;
        rep->vertices = out->vertex_count;
        rep->assigned_points = l->assigned_points;
        rep->unassigned_points = l->unassigned_points;
        rep->energy_before = l->energy_before;
        rep->energy_after = l->energy_after;
        rep->fallback_regions = m.fallback;
        if (m.note) {
            size_t n = strlen(m.note);
            if (n >= sizeof rep->note) n = sizeof rep->note - 1;
            memcpy(rep->note, m.note, n);
            rep->note[n] = '\0';
        }
    }
    if (psimp__lift_progress(opt, 1.0)) r = PSIMP_ERR_CANCELLED;
done:
    psimp__free(ctx, m.pos, m.pos_cap * sizeof(double));
    psimp__free(ctx, m.idx, m.idx_cap * sizeof(psimp_index));
    psimp__free(ctx, m.pstart, m.poly_cap * sizeof(psimp_index));
    psimp__free(ctx, m.pgroup, m.pgroup_cap * sizeof(psimp_index));
    psimp__free(ctx, m.pieces, m.piece_cap * sizeof(psimp__lift_piece));
    psimp__lift_tmp_free(&m.t);
    if (r != PSIMP_OK) {
        psimp_mesh_free(out);
        memset(out, 0, sizeof(*out));
        out->alloc_ctx = ctx;
        if (rep) memset(rep, 0, sizeof(*rep));
    }
    return r;
}

PSIMP_API psimp_result psimp_lift(const psimp_lift_input *input, const psimp_lift_options *opt, psimp_mesh *out,
                                  psimp_lift_report *report)
{
    psimp_lift_labelling l;
    psimp_result r;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = opt ? opt->alloc_ctx : NULL;
    if (report) memset(report, 0, sizeof(*report));
    r = psimp_lift_label(input, opt, &l);
    if (r != PSIMP_OK) return r;
    r = psimp_lift_mesh(input->partition, &l, opt, out, report);
    psimp_lift_labelling_free(&l);
    return r;
}

/* =========================================================================
 * >>mesh   Mesh checker and CityJSON writer                                [impl]
 * =========================================================================
 * Shell ids: 0 for faces of no building (an open surface is fine there), building + 1 else.
 * Geometry per face is computed relative to its first vertex, so UTM coordinates keep their
 * digits. The CityJSON writer goes through a 4 KiB buffer and formats integers itself (no
 * printf: it works under POLYSIMP_NO_STDIO and gives the same bytes everywhere). */

PSIMP_API psimp_mesh_check_options psimp_mesh_check_options_default(void)
{
    psimp_mesh_check_options o;
    memset(&o, 0, sizeof o);
    return o;
}

static void psimp__mesh_problem(psimp_mesh_check_report *r, int kind, size_t face, psimp_index v0, psimp_index v1,
                                double value)
{
    if (r->problem_count < PSIMP_MESH_MAX_PROBLEMS) {
        psimp_mesh_problem *p = &r->problems[r->problem_count];
        p->kind = kind;
        p->face = (psimp_index)face;
        p->v0 = v0;
        p->v1 = v1;
        p->value = value;
    }
    r->problem_count++;
}

/* Building of face f, PSIMP_NONE for none; a mesh without groups is one building (0). */
static psimp_index psimp__mesh_building(const psimp_mesh *m, size_t f)
{
    psimp_index g;
    if (!m->face_group || !m->groups) return 0;
    g = m->face_group[f];
    if (g >= m->group_count) return PSIMP_NONE;
    return m->groups[g].building;
}

static int psimp__mesh_kind(const psimp_mesh *m, size_t f)
{
    psimp_index g;
    if (!m->face_group || !m->groups) return PSIMP_SURFACE_NONE;
    g = m->face_group[f];
    return g < m->group_count ? m->groups[g].kind : PSIMP_SURFACE_NONE;
}

static double psimp__mesh_orient2(const double *a, const double *b, const double *c)
{
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
}
static int psimp__mesh_on_seg(const double *a, const double *b, const double *c)
{
    return c[0] >= (a[0] < b[0] ? a[0] : b[0]) && c[0] <= (a[0] > b[0] ? a[0] : b[0]) &&
           c[1] >= (a[1] < b[1] ? a[1] : b[1]) && c[1] <= (a[1] > b[1] ? a[1] : b[1]);
}
/* Closed segments ab and cd meet (orientation tests with a relative zero band). */
static int psimp__mesh_seg_meet(const double *a, const double *b, const double *c, const double *d)
{
    double s = fabs(b[0] - a[0]) + fabs(b[1] - a[1]) + fabs(d[0] - c[0]) + fabs(d[1] - c[1]);
    double eps = 1e-12 * s * s, o1 = psimp__mesh_orient2(a, b, c), o2 = psimp__mesh_orient2(a, b, d);
    double o3 = psimp__mesh_orient2(c, d, a), o4 = psimp__mesh_orient2(c, d, b);
    int s1 = o1 > eps ? 1 : (o1 < -eps ? -1 : 0), s2 = o2 > eps ? 1 : (o2 < -eps ? -1 : 0);
    int s3 = o3 > eps ? 1 : (o3 < -eps ? -1 : 0), s4 = o4 > eps ? 1 : (o4 < -eps ? -1 : 0);
    if (s1 * s2 < 0 && s3 * s4 < 0) return 1;
    if (s1 == 0 && psimp__mesh_on_seg(a, b, c)) return 1;
    if (s2 == 0 && psimp__mesh_on_seg(a, b, d)) return 1;
    if (s3 == 0 && psimp__mesh_on_seg(c, d, a)) return 1;
    if (s4 == 0 && psimp__mesh_on_seg(c, d, b)) return 1;
    return 0;
}

/* Geometry of one face: planarity, degeneracy, self-intersection. xy: scratch of 2 n doubles. */
static void psimp__mesh_check_face(const psimp_mesh *m, size_t f, double ptol, double atol, double *xy,
                                   psimp_mesh_check_report *r)
{
    const psimp_index *ix = m->face_indices + m->face_offsets[f];
    size_t n = m->face_offsets[f + 1] - m->face_offsets[f], i, j;
    const double *o = m->positions + 3 * (size_t)ix[0];
    double N[3] = {0.0, 0.0, 0.0}, c[3] = {0.0, 0.0, 0.0}, len, err = 0.0, area;
    int axis, degenerate = 0;
    for (i = 0; i < n; ++i) {
        const double *p = m->positions + 3 * (size_t)ix[i], *q = m->positions + 3 * (size_t)ix[(i + 1) % n];
        double px = p[0] - o[0], py = p[1] - o[1], pz = p[2] - o[2], qx = q[0] - o[0], qy = q[1] - o[1], qz = q[2] - o[2];
        N[0] += (py - qy) * (pz + qz);
        N[1] += (pz - qz) * (px + qx);
        N[2] += (px - qx) * (py + qy);
        c[0] += px; c[1] += py; c[2] += pz;
        if (ix[i] == ix[(i + 1) % n] || fabs(px - qx) + fabs(py - qy) + fabs(pz - qz) < 1e-9) degenerate = 1;
        for (j = i + 1; j < n && !degenerate; ++j)
            if (ix[i] == ix[j]) degenerate = 1;
    }
    len = sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2]);
    area = 0.5 * len;
    if (degenerate || !(area >= atol)) {
        r->degenerate_faces++;
        psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_DEGENERATE, f, ix[0], PSIMP_NONE, area);
        return;
    }
    for (i = 0; i < 3; ++i) { c[i] /= (double)n; N[i] /= len; }
    for (i = 0; i < n; ++i) {
        const double *p = m->positions + 3 * (size_t)ix[i];
        double d = fabs((p[0] - o[0] - c[0]) * N[0] + (p[1] - o[1] - c[1]) * N[1] + (p[2] - o[2] - c[2]) * N[2]);
        if (d > err) err = d;
    }
    if (err > r->max_planarity_error) r->max_planarity_error = err;
    if (err > ptol) {
        r->nonplanar_faces++;
        psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_NONPLANAR, f, PSIMP_NONE, PSIMP_NONE, err);
    }
    axis = fabs(N[0]) > fabs(N[1]) ? (fabs(N[0]) > fabs(N[2]) ? 0 : 2) : (fabs(N[1]) > fabs(N[2]) ? 1 : 2);
    for (i = 0; i < n; ++i) { /* project along the dominant normal axis */
        const double *p = m->positions + 3 * (size_t)ix[i];
        xy[2 * i] = p[(axis + 1) % 3] - o[(axis + 1) % 3];
        xy[2 * i + 1] = p[(axis + 2) % 3] - o[(axis + 2) % 3];
    }
    for (i = 0; i < n; ++i)
        for (j = i + 2; j < n; ++j) {
            if (i == 0 && j == n - 1) continue; /* adjacent through the wrap */
            if (psimp__mesh_seg_meet(xy + 2 * i, xy + 2 * ((i + 1) % n), xy + 2 * j, xy + 2 * ((j + 1) % n))) {
                r->self_intersecting_faces++;
                psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_SELF_INTERSECTION, f, ix[i], ix[j], 0.0);
                return;
            }
        }
}

typedef struct psimp__mesh_edge { uint64_t key; psimp_index shell, face; int dir; } psimp__mesh_edge;
static int psimp__mesh_cmp_edge(const void *a, const void *b, void *ctx)
{
    const psimp__mesh_edge *x = (const psimp__mesh_edge *)a, *y = (const psimp__mesh_edge *)b;
    (void)ctx;
    if (x->shell != y->shell) return x->shell < y->shell ? -1 : 1;
    return (x->key > y->key) - (x->key < y->key);
}

static psimp_index psimp__mesh_shell(const psimp_mesh *m, size_t f, int single)
{
    psimp_index b;
    if (single) return 1;
    b = psimp__mesh_building(m, f);
    return b == PSIMP_NONE ? 0 : b + 1;
}

/* Edge use per shell: orientation, boundary, non-manifold; marks shells that are not closed. */
static void psimp__mesh_check_edges(const psimp_mesh *m, psimp__mesh_edge *e, size_t ne, int require_closed,
                                    unsigned char *open, psimp_mesh_check_report *r)
{
    size_t i, j;
    for (i = 0; i < ne; i = j) {
        psimp_index s = e[i].shell;
        size_t k;
        int fwd = 0, bwd = 0;
        for (j = i; j < ne && e[j].shell == s && e[j].key == e[i].key; ++j) {}
        for (k = i; k < j; ++k) { if (e[k].dir) fwd++; else bwd++; }
        r->edges++;
        if (j - i == 2 && fwd == 1) continue;
        open[s] = 1;
        if (j - i > 2) {
            r->nonmanifold_edges++;
            psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_NONMANIFOLD, e[i].face, (psimp_index)(e[i].key >> 32),
                                (psimp_index)(e[i].key & 0xFFFFFFFFu), (double)(j - i));
        } else if (j - i == 2) {
            r->orientation_errors++;
            psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_ORIENTATION, e[i].face, (psimp_index)(e[i].key >> 32),
                                (psimp_index)(e[i].key & 0xFFFFFFFFu), 0.0);
        } else {
            r->boundary_edges++;
            if (require_closed && s != 0)
                psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_BOUNDARY, e[i].face, (psimp_index)(e[i].key >> 32),
                                    (psimp_index)(e[i].key & 0xFFFFFFFFu), 0.0);
        }
    }
    (void)m;
}

PSIMP_API psimp_result psimp_mesh_check(const psimp_mesh *m, const psimp_mesh_check_options *opt,
                                        psimp_mesh_check_report *r)
{
    double ptol = (opt && opt->planarity_tolerance > 0.0) ? opt->planarity_tolerance : 0.01;
    double atol = (opt && opt->area_tolerance > 0.0) ? opt->area_tolerance : 1e-8;
    int single = opt ? opt->single_shell : 0, req = opt ? opt->require_closed : 0;
    void *ctx = opt ? opt->alloc_ctx : NULL;
    size_t f, i, ne = 0, maxn = 3, S = 2, N;
    psimp__mesh_edge *e = NULL;
    double *xy = NULL, *vol = NULL;
    unsigned char *open = NULL, *has = NULL;
    psimp_result res = PSIMP_OK;
    if (!r) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(r, 0, sizeof(*r));
    if (!m || (m->face_count && !m->face_offsets) || (m->vertex_count && !m->positions)) return PSIMP_ERR_INVALID_ARGUMENT;
    r->faces = m->face_count;
    r->vertices = m->vertex_count;
    N = m->face_count ? m->face_offsets[m->face_count] : 0;
    if (N && !m->face_indices) return PSIMP_ERR_INVALID_ARGUMENT;
    for (f = 0; f < m->face_count; ++f) {
        psimp_index b = psimp__mesh_building(m, f);
        if (m->face_offsets[f + 1] < m->face_offsets[f] || m->face_offsets[f + 1] > N) return PSIMP_ERR_INVALID_ARGUMENT;
        if (m->face_offsets[f + 1] - m->face_offsets[f] > maxn) maxn = m->face_offsets[f + 1] - m->face_offsets[f];
        if (!single && b != PSIMP_NONE && (size_t)b + 2 > S) S = (size_t)b + 2;
    }
    e = PSIMP__CAST(psimp__mesh_edge *, psimp__alloc_array(ctx, N ? N : 1, sizeof(*e)));
    xy = PSIMP__CAST(double *, psimp__alloc_array(ctx, maxn, 2 * sizeof(double)));
    vol = PSIMP__CAST(double *, psimp__calloc_array(ctx, S, sizeof(double)));
    open = PSIMP__CAST(unsigned char *, psimp__calloc_array(ctx, S, 1));
    has = PSIMP__CAST(unsigned char *, psimp__calloc_array(ctx, S, 1));
    if (!e || !xy || !vol || !open || !has) { res = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (f = 0; f < m->face_count; ++f) {
        size_t s = m->face_offsets[f], n = m->face_offsets[f + 1] - s, bad = n < 3;
        psimp_index sh = psimp__mesh_shell(m, f, single);
        for (i = 0; i < n; ++i) if (m->face_indices[s + i] >= m->vertex_count) bad = 1;
        has[sh] = 1;
        if (bad) {
            r->index_errors++;
            open[sh] = 1;
            psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_INDEX, f, PSIMP_NONE, PSIMP_NONE, 0.0);
            continue;
        }
        psimp__mesh_check_face(m, f, ptol, atol, xy, r);
        for (i = 0; i < n; ++i) {
            uint64_t u = m->face_indices[s + i], v = m->face_indices[s + (i + 1) % n];
            e[ne].key = u < v ? (u << 32 | v) : (v << 32 | u);
            e[ne].dir = u < v;
            e[ne].shell = sh;
            e[ne].face = (psimp_index)f;
            ne++;
        }
    }
    if ((res = psimp__sort(ctx, e, ne, sizeof(*e), psimp__mesh_cmp_edge, NULL)) != PSIMP_OK) goto done;
    psimp__mesh_check_edges(m, e, ne, req, open, r);
    for (f = 0; f < m->face_count; ++f) { /* signed volumes, relative to the shell's first vertex */
        size_t s = m->face_offsets[f], n = m->face_offsets[f + 1] - s;
        psimp_index sh = psimp__mesh_shell(m, f, single);
        const double *o, *a;
        if (open[sh] || n < 3) continue;
        o = m->positions;  /* any fixed point works for a closed shell: the mesh's first vertex */
        a = m->positions + 3 * (size_t)m->face_indices[s];
        for (i = 1; i + 1 < n; ++i) {
            const double *b = m->positions + 3 * (size_t)m->face_indices[s + i];
            const double *c = m->positions + 3 * (size_t)m->face_indices[s + i + 1];
            double ax = a[0] - o[0], ay = a[1] - o[1], az = a[2] - o[2], bx = b[0] - o[0], by = b[1] - o[1];
            double bz = b[2] - o[2], cx = c[0] - o[0], cy = c[1] - o[1], cz = c[2] - o[2];
            vol[sh] += (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)) / 6.0;
        }
    }
    for (i = 0; i < S; ++i) {
        if (!has[i]) continue;
        r->shells++;
        if (open[i]) continue;
        r->closed_shells++;
        if (!(vol[i] > 0.0)) {
            r->inverted_shells++;
            psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_INVERTED, 0, (psimp_index)i, PSIMP_NONE, vol[i]);
        }
    }
    r->valid = r->problem_count == 0;
done:
    psimp__free(ctx, e, (N ? N : 1) * sizeof(*e));
    psimp__free(ctx, xy, maxn * 2 * sizeof(double));
    psimp__free(ctx, vol, S * sizeof(double));
    psimp__free(ctx, open, S);
    psimp__free(ctx, has, S);
    if (res != PSIMP_OK) memset(r, 0, sizeof(*r));
    return res;
}

/* ---- CityJSON ---- */
PSIMP_API psimp_cityjson_options psimp_cityjson_options_default(void)
{
    psimp_cityjson_options o;
    memset(&o, 0, sizeof o);
    return o;
}

typedef struct psimp__cj_out {
    psimp_mesh_write_fn write;
    void *user;
    size_t n;
    int failed;
    char buf[4096];
} psimp__cj_out;

static void psimp__cj_flush(psimp__cj_out *o)
{
    if (o->n && !o->failed && o->write(o->user, o->buf, o->n) != 0) o->failed = 1;
    o->n = 0;
}
static void psimp__cj_puts(psimp__cj_out *o, const char *s)
{
    while (*s) {
        if (o->n == sizeof o->buf) psimp__cj_flush(o);
        o->buf[o->n++] = *s++;
    }
}
static void psimp__cj_int(psimp__cj_out *o, long long v)
{
    char d[24];
    int n = 0;
    unsigned long long u = v < 0 ? (unsigned long long)(-(v + 1)) + 1u : (unsigned long long)v;
    if (v < 0) psimp__cj_puts(o, "-");
    do { d[n++] = (char)('0' + (int)(u % 10u)); u /= 10u; } while (u && n < 23);
    while (n > 0) {
        char c[2];
        c[0] = d[--n];
        c[1] = '\0';
        psimp__cj_puts(o, c);
    }
}
/* A JSON string with ", \ and control characters escaped. */
static void psimp__cj_string(psimp__cj_out *o, const char *s)
{
    static const char hex[] = "0123456789abcdef";
    char e[7];
    psimp__cj_puts(o, "\"");
    for (; *s; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\') { e[0] = '\\'; e[1] = (char)c; e[2] = '\0'; }
        else if (c < 0x20) { e[0] = '\\'; e[1] = 'u'; e[2] = '0'; e[3] = '0'; e[4] = hex[c >> 4]; e[5] = hex[c & 15]; e[6] = '\0'; }
        else { e[0] = (char)c; e[1] = '\0'; }
        psimp__cj_puts(o, e);
    }
    psimp__cj_puts(o, "\"");
}

/* 1 when the faces list[0..n) use every edge once in each direction. e: scratch. */
static psimp_result psimp__cj_closed(const psimp_mesh *m, const psimp_index *list, size_t n, psimp__mesh_edge *e,
                                     void *ctx, int *closed)
{
    size_t i, k, ne = 0;
    psimp_result r;
    *closed = 1;
    for (i = 0; i < n; ++i) {
        size_t s = m->face_offsets[list[i]], c = m->face_offsets[list[i] + 1] - s;
        for (k = 0; k < c; ++k) {
            uint64_t u = m->face_indices[s + k], v = m->face_indices[s + (k + 1) % c];
            e[ne].key = u < v ? (u << 32 | v) : (v << 32 | u);
            e[ne].dir = u < v;
            e[ne].shell = 0;
            e[ne].face = list[i];
            ne++;
        }
    }
    if ((r = psimp__sort(ctx, e, ne, sizeof(*e), psimp__mesh_cmp_edge, NULL)) != PSIMP_OK) return r;
    for (i = 0; i < ne; i += 2)
        if (i + 1 >= ne || e[i].key != e[i + 1].key || e[i].dir == e[i + 1].dir ||
            (i + 2 < ne && e[i + 2].key == e[i].key)) { *closed = 0; break; }
    return PSIMP_OK;
}

/* One Building object: faces list[0..n); vertex ids renumbered in order of first use. */
static psimp_result psimp__cj_building(psimp__cj_out *o, const psimp_mesh *m, const char *prefix, psimp_index b,
                                       const psimp_index *list, size_t n, psimp__mesh_edge *e, void *ctx,
                                       psimp_index *vmap, psimp_index *order, size_t *used, int first)
{
    static const char *const sem[4] = {"null", "0", "1", "2"};
    size_t i, k;
    int closed;
    psimp_result r = psimp__cj_closed(m, list, n, e, ctx, &closed);
    if (r != PSIMP_OK) return r;
    psimp__cj_puts(o, first ? "\n" : ",\n");
    psimp__cj_puts(o, "\"");
    psimp__cj_puts(o, prefix);
    psimp__cj_int(o, (long long)b);
    psimp__cj_puts(o, "\":{\"type\":\"Building\",\"geometry\":[{\"type\":\"");
    psimp__cj_puts(o, closed ? "Solid" : "MultiSurface");
    psimp__cj_puts(o, "\",\"lod\":\"2.2\",\"boundaries\":[");
    if (closed) psimp__cj_puts(o, "[");
    for (i = 0; i < n; ++i) {
        size_t s = m->face_offsets[list[i]], c = m->face_offsets[list[i] + 1] - s;
        psimp__cj_puts(o, i ? ",[[" : "[[");
        for (k = 0; k < c; ++k) {
            psimp_index v = m->face_indices[s + k];
            if (vmap[v] == PSIMP_NONE) { vmap[v] = (psimp_index)*used; order[(*used)++] = v; }
            if (k) psimp__cj_puts(o, ",");
            psimp__cj_int(o, (long long)vmap[v]);
        }
        psimp__cj_puts(o, "]]");
    }
    if (closed) psimp__cj_puts(o, "]");
    psimp__cj_puts(o, "],\"semantics\":{\"surfaces\":[{\"type\":\"RoofSurface\"},{\"type\":\"WallSurface\"},"
                      "{\"type\":\"GroundSurface\"}],\"values\":[");
    if (closed) psimp__cj_puts(o, "[");
    for (i = 0; i < n; ++i) {
        int kind = psimp__mesh_kind(m, list[i]);
        if (i) psimp__cj_puts(o, ",");
        psimp__cj_puts(o, sem[kind >= 0 && kind <= 3 ? kind : 0]);
    }
    psimp__cj_puts(o, closed ? "]]}}]}" : "]}}]}");
    return PSIMP_OK;
}

/* "vertices", "transform" and "metadata": integers relative to the floor of the minimum. */
static psimp_result psimp__cj_tail(psimp__cj_out *o, const psimp_mesh *m, const psimp_cityjson_options *opt,
                                   const psimp_index *order, size_t used, int decimals)
{
    double lo[3] = {0.0, 0.0, 0.0}, mult = 1.0;
    size_t i;
    int k;
    for (k = 0; k < decimals; ++k) mult *= 10.0;
    for (i = 0; i < used; ++i)
        for (k = 0; k < 3; ++k) {
            double x = m->positions[3 * (size_t)order[i] + (size_t)k];
            if (i == 0 || x < lo[k]) lo[k] = x;
        }
    for (k = 0; k < 3; ++k) lo[k] = floor(lo[k]);
    psimp__cj_puts(o, "\n},\"vertices\":[");
    for (i = 0; i < used; ++i) {
        psimp__cj_puts(o, i ? ",[" : "\n[");
        for (k = 0; k < 3; ++k) {
            double q = (m->positions[3 * (size_t)order[i] + (size_t)k] - lo[k]) * mult;
            if (!(fabs(q) < 9e15)) return PSIMP_ERR_TOO_LARGE;
            if (k) psimp__cj_puts(o, ",");
            psimp__cj_int(o, (long long)floor(q + 0.5));
        }
        psimp__cj_puts(o, "]");
    }
    psimp__cj_puts(o, "],\n\"transform\":{\"scale\":[");
    for (k = 0; k < 3; ++k) {
        int d;
        if (k) psimp__cj_puts(o, ",");
        if (decimals == 0) { psimp__cj_puts(o, "1"); continue; }
        psimp__cj_puts(o, "0.");
        for (d = 1; d < decimals; ++d) psimp__cj_puts(o, "0");
        psimp__cj_puts(o, "1");
    }
    psimp__cj_puts(o, "],\"translate\":[");
    for (k = 0; k < 3; ++k) {
        if (k) psimp__cj_puts(o, ",");
        psimp__cj_int(o, (long long)lo[k]);
    }
    psimp__cj_puts(o, "]}");
    if (opt && opt->reference_system) {
        psimp__cj_puts(o, ",\n\"metadata\":{\"referenceSystem\":");
        psimp__cj_string(o, opt->reference_system);
        psimp__cj_puts(o, "}");
    }
    psimp__cj_puts(o, "\n}\n");
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_cityjson_write(const psimp_mesh *m, const psimp_cityjson_options *opt,
                                            psimp_mesh_write_fn write, void *user)
{
    void *ctx = opt ? opt->alloc_ctx : NULL;
    int decimals = (opt && opt->decimals > 0) ? opt->decimals : 3;
    const char *prefix = (opt && opt->id_prefix) ? opt->id_prefix : "building_";
    size_t f, i, B = 0, N, used = 0, nb = 0;
    psimp_index *boff = NULL, *list = NULL, *vmap = NULL, *order = NULL, *fill = NULL;
    psimp__mesh_edge *e = NULL;
    psimp__cj_out *o = NULL;
    psimp_result r = PSIMP_OK;
    if (!m || !write || decimals > 9 || (m->face_count && !m->face_offsets)) return PSIMP_ERR_INVALID_ARGUMENT;
    N = m->face_count ? m->face_offsets[m->face_count] : 0;
    if ((N && !m->face_indices) || (m->vertex_count && !m->positions)) return PSIMP_ERR_INVALID_ARGUMENT;
    for (i = 0; i < N; ++i)
        if (m->face_indices[i] >= m->vertex_count) return PSIMP_ERR_INVALID_ARGUMENT;
    for (i = 0; i < 3 * m->vertex_count; ++i)
        if (!psimp__isfinite(m->positions[i])) return PSIMP_ERR_NONFINITE;
    for (f = 0; f < m->face_count; ++f) {
        psimp_index b = psimp__mesh_building(m, f);
        if (m->face_offsets[f + 1] < m->face_offsets[f] || m->face_offsets[f + 1] > N) return PSIMP_ERR_INVALID_ARGUMENT;
        if (b != PSIMP_NONE && (size_t)b + 1 > B) B = (size_t)b + 1;
    }
    if (B >= PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
    boff = PSIMP__CAST(psimp_index *, psimp__calloc_array(ctx, B + 1, sizeof(psimp_index)));
    fill = PSIMP__CAST(psimp_index *, psimp__calloc_array(ctx, B + 1, sizeof(psimp_index)));
    list = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, m->face_count + 1, sizeof(psimp_index)));
    vmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, m->vertex_count + 1, sizeof(psimp_index)));
    order = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, m->vertex_count + 1, sizeof(psimp_index)));
    e = PSIMP__CAST(psimp__mesh_edge *, psimp__alloc_array(ctx, N + 1, sizeof(*e)));
    o = PSIMP__CAST(psimp__cj_out *, psimp__alloc(ctx, sizeof(*o)));
    if (!boff || !fill || !list || !vmap || !order || !e || !o) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    o->write = write; o->user = user; o->n = 0; o->failed = 0;
    for (f = 0; f < m->face_count; ++f) { psimp_index b = psimp__mesh_building(m, f); if (b != PSIMP_NONE) boff[b + 1]++; }
    for (i = 0; i < B; ++i) boff[i + 1] += boff[i];
    for (f = 0; f < m->face_count; ++f) {
        psimp_index b = psimp__mesh_building(m, f);
        if (b != PSIMP_NONE) list[boff[b] + fill[b]++] = (psimp_index)f;
    }
    for (i = 0; i < m->vertex_count; ++i) vmap[i] = PSIMP_NONE;
    psimp__cj_puts(o, "{\"type\":\"CityJSON\",\"version\":\"2.0\",\"CityObjects\":{");
    for (i = 0; i < B && r == PSIMP_OK; ++i) {
        if (boff[i + 1] == boff[i]) continue;
        r = psimp__cj_building(o, m, prefix, (psimp_index)i, list + boff[i], boff[i + 1] - boff[i], e, ctx, vmap,
                               order, &used, nb++ == 0);
        if (o->failed) r = PSIMP_ERR_IO;
    }
    if (r == PSIMP_OK) r = psimp__cj_tail(o, m, opt, order, used, decimals);
    if (r == PSIMP_OK) { psimp__cj_flush(o); if (o->failed) r = PSIMP_ERR_IO; }
done:
    psimp__free(ctx, boff, (B + 1) * sizeof(psimp_index));
    psimp__free(ctx, fill, (B + 1) * sizeof(psimp_index));
    psimp__free(ctx, list, (m->face_count + 1) * sizeof(psimp_index));
    psimp__free(ctx, vmap, (m->vertex_count + 1) * sizeof(psimp_index));
    psimp__free(ctx, order, (m->vertex_count + 1) * sizeof(psimp_index));
    psimp__free(ctx, e, (N + 1) * sizeof(*e));
    psimp__free(ctx, o, sizeof(*o));
    return r;
}

#ifndef POLYSIMP_NO_STDIO
static int psimp__cj_file_write(void *user, const void *data, size_t size)
{
    return fwrite(data, 1, size, (FILE *)user) == size ? 0 : 1;
}
PSIMP_API psimp_result psimp_cityjson_save(const char *path, const psimp_mesh *mesh, const psimp_cityjson_options *opt)
{
    FILE *f;
    psimp_result r;
    if (!path || !mesh) return PSIMP_ERR_INVALID_ARGUMENT;
    f = fopen(path, "wb");
    if (!f) return PSIMP_ERR_IO;
    r = psimp_cityjson_write(mesh, opt, psimp__cj_file_write, f);
    if (fclose(f) != 0 && r == PSIMP_OK) r = PSIMP_ERR_IO;
    return r;
}
#endif

/* =========================================================================
 * >>svg   SVG pictures of partitions and meshes (paper figures 1, 6, 7)   [impl]
 * =========================================================================
 * Output is buffered in the caller's psimp_svg_writer (no allocation) and flushed through the
 * callback; the first failure sticks (PSIMP_ERR_IO) and later output is dropped. Everything that
 * can fail otherwise (validation, allocation) happens before a picture writes its first byte, so
 * a failed panel leaves the document well formed. Numbers: own fixed-point formatter, round half
 * up on |v|, trailing zeros dropped, never "-0", non-finite written as 0 (inputs are checked
 * first, so that only guards the layout arithmetic). Pairs of lines at a vertex are the distinct
 * lines of the half-edges that start or end there (and its two defining lines), box sides left
 * out as in psimp_partition_count_orthogonal: the box is not data. */

#define PSIMP__SVG_PI 3.14159265358979323846

/* ---- output primitives ---- */

static void psimp__svg_flush(psimp_svg_writer *w)
{
    if (w->status == PSIMP_OK && w->used > 0 && w->write(w->user, w->buf, w->used) != 0)
        w->status = PSIMP_ERR_IO;
    w->used = 0;
}

static void psimp__svg_put(psimp_svg_writer *w, const char *s, size_t n)
{
    while (n > 0 && w->status == PSIMP_OK) {
        size_t room = sizeof(w->buf) - w->used, k = n < room ? n : room;
        memcpy(w->buf + w->used, s, k);
        w->used += k; s += k; n -= k;
        if (w->used == sizeof(w->buf)) psimp__svg_flush(w);
    }
}

static void psimp__svg_puts(psimp_svg_writer *w, const char *s) { psimp__svg_put(w, s, strlen(s)); }

/* PSIMP_OK when w may be written to: begun, and no write failed yet. */
static psimp_result psimp__svg_ready(const psimp_svg_writer *w)
{
    if (!w) return PSIMP_ERR_INVALID_ARGUMENT;
    if (w->status != PSIMP_OK) return w->status;
    return w->write ? PSIMP_OK : PSIMP_ERR_INVALID_ARGUMENT; /* a zeroed, never begun writer */
}

/* Fixed-point text of v with at most `decimals` (0..4) decimals into out (>= 32 bytes). */
static size_t psimp__svg_fmt(char *out, double v, int decimals)
{
    static const double scales[5] = {1.0, 10.0, 100.0, 1000.0, 10000.0};
    char tmp[32];
    size_t n = 0, t = 0;
    unsigned long long r, ip, fp, sc;
    int neg = v < 0.0, d;
    if (decimals < 0) decimals = 0;
    if (decimals > 4) decimals = 4;
    if (!psimp__isfinite(v)) v = 0.0;
    if (neg) v = -v;
    if (v > 1e14) v = 1e14;
    sc = (unsigned long long)scales[decimals];
    r = (unsigned long long)floor(v * scales[decimals] + 0.5);
    ip = r / sc; fp = r % sc;
    if (neg && r != 0) out[n++] = '-';
    do { tmp[t++] = (char)('0' + (int)(ip % 10)); ip /= 10; } while (ip > 0);
    while (t > 0) out[n++] = tmp[--t];
    if (fp != 0) {
        out[n++] = '.';
        for (d = decimals - 1; d >= 0; --d) { /* digits of fp, most significant first */
            unsigned long long div = (unsigned long long)scales[d];
            out[n++] = (char)('0' + (int)((fp / div) % 10));
        }
        while (out[n - 1] == '0') --n;
    }
    out[n] = '\0';
    return n;
}

static void psimp__svg_numd(psimp_svg_writer *w, double v, int decimals)
{
    char b[32];
    psimp__svg_put(w, b, psimp__svg_fmt(b, v, decimals));
}
static void psimp__svg_num(psimp_svg_writer *w, double v) { psimp__svg_numd(w, v, 2); }

static void psimp__svg_uint(psimp_svg_writer *w, size_t v)
{
    char t[32];
    size_t n = 0;
    do { t[n++] = (char)('0' + (int)(v % 10)); v /= 10; } while (v > 0);
    while (n > 0) psimp__svg_put(w, &t[--n], 1);
}

/* name="v" with a leading space, e.g. psimp__svg_attr(w, "x", 3) gives ` x="3"`. */
static void psimp__svg_attr(psimp_svg_writer *w, const char *name, double v)
{
    psimp__svg_puts(w, " ");
    psimp__svg_puts(w, name);
    psimp__svg_puts(w, "=\"");
    psimp__svg_num(w, v);
    psimp__svg_puts(w, "\"");
}

static void psimp__svg_rgb(psimp_svg_writer *w, const unsigned char *rgb)
{
    static const char hex[] = "0123456789abcdef";
    char b[7];
    int i;
    b[0] = '#';
    for (i = 0; i < 3; ++i) { b[1 + 2 * i] = hex[rgb[i] >> 4]; b[2 + 2 * i] = hex[rgb[i] & 15]; }
    psimp__svg_put(w, b, 7);
}

/* Text escaped for XML: & < > " ' as entities, other control characters as spaces. */
static void psimp__svg_escaped(psimp_svg_writer *w, const char *s)
{
    for (; *s; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '&') psimp__svg_puts(w, "&amp;");
        else if (c == '<') psimp__svg_puts(w, "&lt;");
        else if (c == '>') psimp__svg_puts(w, "&gt;");
        else if (c == '"') psimp__svg_puts(w, "&quot;");
        else if (c == '\'') psimp__svg_puts(w, "&apos;");
        else if (c < 0x20 || c == 0x7f) psimp__svg_puts(w, " ");
        else psimp__svg_put(w, s, 1);
    }
}

/* <text> start tag; anchor is NULL (start), "middle" or "end". The caller writes the content
 * and "</text>". */
static void psimp__svg_text_open(psimp_svg_writer *w, double x, double y, double size, const char *anchor)
{
    psimp__svg_puts(w, "<text");
    psimp__svg_attr(w, "x", x);
    psimp__svg_attr(w, "y", y);
    psimp__svg_attr(w, "font-size", size);
    if (anchor) { psimp__svg_puts(w, " text-anchor=\""); psimp__svg_puts(w, anchor); psimp__svg_puts(w, "\""); }
    psimp__svg_puts(w, ">");
}

static void psimp__svg_rect(psimp_svg_writer *w, double x, double y, double wd, double ht, const char *fill)
{
    psimp__svg_puts(w, "<rect");
    psimp__svg_attr(w, "x", x);
    psimp__svg_attr(w, "y", y);
    psimp__svg_attr(w, "width", wd);
    psimp__svg_attr(w, "height", ht);
    psimp__svg_puts(w, " fill=\"");
    psimp__svg_puts(w, fill);
    psimp__svg_puts(w, "\"/>\n");
}

static psimp_svg_options psimp__svg_opts(const psimp_svg_options *opt)
{
    psimp_svg_options o = opt ? *opt : psimp_svg_options_default();
    if (!(o.width_px > 0.0) || !psimp__isfinite(o.width_px)) o.width_px = 800.0;
    if (o.angle_bins <= 0) o.angle_bins = 18;
    if (o.length_bins <= 0) o.length_bins = 20;
    if (o.angle_bins > 1000) o.angle_bins = 1000;
    if (o.length_bins > 1000) o.length_bins = 1000;
    if (o.elevation_degrees == 0.0 || !psimp__isfinite(o.elevation_degrees)) o.elevation_degrees = 35.0;
    if (o.elevation_degrees > 90.0) o.elevation_degrees = 90.0;
    if (o.elevation_degrees < -90.0) o.elevation_degrees = -90.0;
    if (!psimp__isfinite(o.azimuth_degrees)) o.azimuth_degrees = -60.0;
    if (!(o.stroke_px > 0.0) || !psimp__isfinite(o.stroke_px)) o.stroke_px = 0.6;
    return o;
}

PSIMP_API psimp_svg_options psimp_svg_options_default(void)
{
    psimp_svg_options o;
    memset(&o, 0, sizeof(o));
    o.width_px = 800.0;
    o.draw_histograms = 1;
    o.draw_counts = 1;
    o.angle_bins = 18;
    o.length_bins = 20;
    o.azimuth_degrees = -60.0;
    o.elevation_degrees = 35.0;
    o.stroke_px = 0.6;
    return o;
}

/* ---- the partition: validation and histograms ---- */

/* Every index in range and every coordinate finite, so that drawing cannot fail half-way. */
static psimp_result psimp__svg_check_partition(const psimp_partition *p)
{
    size_t i, H = p->halfedge_count, V = p->vertex_count, L = p->line_count;
    if ((H && !p->halfedges) || (V && !p->vertices) || (L && !p->lines) || (p->face_count && !p->faces) ||
        (p->segment_count && !p->segments))
        return PSIMP_ERR_INVALID_ARGUMENT;
    if (!psimp__isfinite(p->frame.cx) || !psimp__isfinite(p->frame.cy) || !psimp__isfinite(p->frame.scale))
        return PSIMP_ERR_NONFINITE;
    if (!(p->frame.scale > 0.0)) return PSIMP_ERR_INVALID_ARGUMENT;
    for (i = 0; i < 4; ++i)
        if (!psimp__isfinite(p->box[i])) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < p->face_count; ++i)
        if (p->faces[i].first > H || p->faces[i].count > H - p->faces[i].first) return PSIMP_ERR_INVALID_ARGUMENT;
    for (i = 0; i < H; ++i) {
        const psimp_partition_halfedge *h = &p->halfedges[i];
        if (h->origin >= V || h->line >= L || (h->twin != PSIMP_NONE && h->twin >= H))
            return PSIMP_ERR_INVALID_ARGUMENT;
    }
    for (i = 0; i < V; ++i)
        if (!psimp__isfinite(p->vertices[i].x) || !psimp__isfinite(p->vertices[i].y)) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < L; ++i) {
        psimp_line2 l = p->lines[i].line;
        if (!psimp__isfinite(l.a) || !psimp__isfinite(l.b)) return PSIMP_ERR_NONFINITE;
        if (l.a == 0.0 && l.b == 0.0) return PSIMP_ERR_INVALID_ARGUMENT;
    }
    for (i = 0; i < p->segment_count; ++i) {
        const psimp_segment2 *s = &p->segments[i];
        if (!psimp__isfinite(s->x0) || !psimp__isfinite(s->y0) || !psimp__isfinite(s->x1) || !psimp__isfinite(s->y1))
            return PSIMP_ERR_NONFINITE;
    }
    return PSIMP_OK;
}

static size_t psimp__svg_bin(double v, double range, size_t n)
{
    double t = v / range * (double)n;
    if (!(t > 0.0)) return 0;
    return t >= (double)n ? n - 1 : (size_t)t;
}

/* Visits the (vertex, line) incidences: both ends of every face half-edge, and each vertex's
 * two defining lines. Pass 0 counts into offs[v]; pass 1 appends at ent[offs[v]++]. */
static void psimp__svg_incidences(const psimp_partition *p, size_t *offs, psimp_index *ent, int pass)
{
    size_t f, v;
    for (f = 0; f < p->face_count; ++f) {
        psimp_index first = p->faces[f].first, n = p->faces[f].count, i;
        for (i = 0; i < n; ++i) {
            psimp_index line = p->halfedges[first + i].line;
            size_t a = p->halfedges[first + i].origin, b = p->halfedges[first + (i + 1) % n].origin;
            if (pass == 0) { offs[a]++; offs[b]++; }
            else { ent[offs[a]++] = line; ent[offs[b]++] = line; }
        }
    }
    for (v = 0; v < p->vertex_count; ++v) {
        psimp_index l0 = p->vertices[v].line0, l1 = p->vertices[v].line1;
        if (l0 < p->line_count) { if (pass == 0) offs[v]++; else ent[offs[v]++] = l0; }
        if (l1 < p->line_count) { if (pass == 0) offs[v]++; else ent[offs[v]++] = l1; }
    }
}

/* The lines at each vertex, CSR: lines of vertex v are ent[offs[v] .. offs[v + 1]) (with
 * repeats); offs has vertex_count + 1 entries, ent *out_total (>= 1). */
static psimp_result psimp__svg_vertex_lines(const psimp_partition *p, void *ctx, size_t **out_offs,
                                            psimp_index **out_ent, size_t *out_total)
{
    size_t V = p->vertex_count, total = 0, v, c, *offs;
    psimp_index *ent;
    *out_offs = NULL; *out_ent = NULL; *out_total = 0;
    if (V == SIZE_MAX) return PSIMP_ERR_TOO_LARGE;
    offs = PSIMP__CAST(size_t *, psimp__calloc_array(ctx, V + 1, sizeof(size_t)));
    if (!offs) return PSIMP_ERR_OUT_OF_MEMORY;
    psimp__svg_incidences(p, offs, NULL, 0);
    /* counts -> starts; the total is at most 2 (sum of face sizes + V), far from SIZE_MAX */
    for (v = 0; v < V; ++v) { c = offs[v]; offs[v] = total; total += c; }
    offs[V] = total;
    ent = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, total ? total : 1, sizeof(psimp_index)));
    if (!ent) { psimp__free(ctx, offs, (V + 1) * sizeof(size_t)); return PSIMP_ERR_OUT_OF_MEMORY; }
    psimp__svg_incidences(p, offs, ent, 1);
    for (v = V; v > 0; --v) offs[v] = offs[v - 1]; /* the fill advanced each start to the next */
    offs[0] = 0;
    *out_offs = offs; *out_ent = ent; *out_total = total ? total : 1;
    return PSIMP_OK;
}

/* Deviation |90 - angle| in degrees between two lines (any scale). */
static double psimp__svg_deviation(psimp_line2 a, psimp_line2 b)
{
    double dot = fabs(a.a * b.a + a.b * b.b), cross = fabs(a.a * b.b - a.b * b.a);
    return atan2(dot, cross) * (180.0 / PSIMP__SVG_PI);
}

/* Pairs of distinct non-box lines at each vertex. Orthogonality uses the test of
 * psimp_partition_count_orthogonal (|dot2d| <= sin tol), so the two counts agree. */
static void psimp__svg_count_angles(const psimp_partition *p, const size_t *offs, const psimp_index *ent,
                                    size_t *bins, size_t n, double range, psimp_partition_stats *st)
{
    double s = sin(PSIMP_ORTHOGONAL_DEGREES * PSIMP__SVG_PI / 180.0);
    size_t v, i, j, k;
    for (v = 0; v < p->vertex_count; ++v) {
        for (i = offs[v]; i < offs[v + 1]; ++i) {
            if (p->lines[ent[i]].is_boundary) continue;
            for (k = offs[v]; k < i && ent[k] != ent[i]; ++k) {}
            if (k < i) continue; /* a repeat of an earlier line */
            for (j = i + 1; j < offs[v + 1]; ++j) {
                psimp_line2 a = p->lines[ent[i]].line, b = p->lines[ent[j]].line;
                if (ent[j] == ent[i] || p->lines[ent[j]].is_boundary) continue;
                for (k = offs[v]; k < j && ent[k] != ent[j]; ++k) {}
                if (k < j) continue;
                st->pair_count++;
                if (fabs(psimp_line2_dot2d(a, b)) <= s) st->orthogonal_count++;
                if (n) bins[psimp__svg_bin(psimp__svg_deviation(a, b), range, n)]++;
            }
        }
    }
}

static double psimp__svg_halfedge_length(const psimp_partition *p, psimp_index first, psimp_index n, psimp_index i)
{
    const psimp_partition_vertex *a = &p->vertices[p->halfedges[first + i].origin];
    const psimp_partition_vertex *b = &p->vertices[p->halfedges[first + (i + 1) % n].origin];
    double dx = b->x - a->x, dy = b->y - a->y;
    return sqrt(dx * dx + dy * dy) * p->frame.scale;
}

/* Edge lengths: pass 0 gets min/max/count, then the bins (twin pairs once). */
static void psimp__svg_count_lengths(const psimp_partition *p, size_t *bins, size_t n, double range,
                                     psimp_partition_stats *st)
{
    size_t f, pass;
    for (pass = 0; pass < 2; ++pass) {
        if (pass == 1) {
            st->length_range = range > 0.0 ? range : (st->length_max > 0.0 ? st->length_max : 1.0);
            if (!n) break;
        }
        for (f = 0; f < p->face_count; ++f) {
            psimp_index first = p->faces[f].first, cnt = p->faces[f].count, i;
            for (i = 0; i < cnt; ++i) {
                psimp_index h = first + i, t = p->halfedges[h].twin;
                double len;
                if (t != PSIMP_NONE && t < h) continue;
                len = psimp__svg_halfedge_length(p, first, cnt, i);
                if (pass == 1) { bins[psimp__svg_bin(len, st->length_range, n)]++; continue; }
                if (st->edge_count == 0 || len < st->length_min) st->length_min = len;
                if (len > st->length_max) st->length_max = len;
                st->edge_count++;
            }
        }
    }
}

PSIMP_API psimp_result psimp_partition_histograms(const psimp_partition *p,
                                                  size_t *angle_bins, size_t n_angle, double angle_range_degrees,
                                                  size_t *length_bins, size_t n_length, double length_range,
                                                  void *alloc_ctx, psimp_partition_stats *out)
{
    psimp_partition_stats st;
    psimp_result r;
    size_t *offs = NULL, total = 0;
    psimp_index *ent = NULL;
    memset(&st, 0, sizeof(st));
    if (angle_bins) memset(angle_bins, 0, n_angle * sizeof(size_t));
    if (length_bins) memset(length_bins, 0, n_length * sizeof(size_t));
    if (out) memset(out, 0, sizeof(*out));
    if (!p || (n_angle && !angle_bins) || (n_length && !length_bins) || !(angle_range_degrees >= 0.0) ||
        !(length_range >= 0.0) || !psimp__isfinite(angle_range_degrees) || !psimp__isfinite(length_range))
        return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_check_partition(p);
    if (r != PSIMP_OK) return r;
    r = psimp__svg_vertex_lines(p, alloc_ctx, &offs, &ent, &total);
    if (r != PSIMP_OK) return r;
    st.line_count = p->line_count;
    st.vertex_count = p->vertex_count;
    st.face_count = p->face_count;
    st.angle_range_degrees = angle_range_degrees > 0.0 ? angle_range_degrees : 90.0;
    psimp__svg_count_angles(p, offs, ent, angle_bins, n_angle, st.angle_range_degrees, &st);
    psimp__svg_count_lengths(p, length_bins, n_length, length_range, &st);
    psimp__free(alloc_ctx, offs, (p->vertex_count + 1) * sizeof(size_t));
    psimp__free(alloc_ctx, ent, total * sizeof(psimp_index));
    if (out) *out = st;
    return PSIMP_OK;
}

/* ---- the partition picture ---- */

/* Vertical layout of a picture `width` pixels wide (the drawing's height excluded). */
typedef struct psimp__svg_layout {
    double fs, pad, title_h, counts_h, hist_h;
} psimp__svg_layout;

static psimp__svg_layout psimp__svg_layout_for(double width, const psimp_svg_options *o, int hist_allowed)
{
    psimp__svg_layout L;
    L.fs = width / 55.0;
    if (L.fs < 7.0) L.fs = 7.0;
    if (L.fs > 13.0) L.fs = 13.0;
    L.pad = 0.8 * L.fs;
    L.title_h = o->title ? 2.0 * L.fs : 0.0;
    L.counts_h = o->draw_counts ? 1.8 * L.fs : 0.0;
    L.hist_h = 0.0;
    if (hist_allowed && o->draw_histograms) {
        L.hist_h = 0.24 * width;
        if (L.hist_h < 9.0 * L.fs) L.hist_h = 9.0 * L.fs;
    }
    return L;
}

/* World extent drawn: the box, or the vertices' bounding box when the box is empty. */
static void psimp__svg_extent(const psimp_partition *p, double e[4])
{
    size_t i;
    memcpy(e, p->box, 4 * sizeof(double));
    if (e[2] > e[0] && e[3] > e[1]) return;
    for (i = 0; i < p->vertex_count; ++i) {
        psimp_vec2 q, n;
        n.x = p->vertices[i].x; n.y = p->vertices[i].y;
        q = psimp_frame_to_world(&p->frame, n);
        if (i == 0 || q.x < e[0]) e[0] = q.x;
        if (i == 0 || q.y < e[1]) e[1] = q.y;
        if (i == 0 || q.x > e[2]) e[2] = q.x;
        if (i == 0 || q.y > e[3]) e[3] = q.y;
    }
    if (!(e[2] > e[0])) { e[0] -= 0.5; e[2] = e[0] + 1.0; }
    if (!(e[3] > e[1])) { e[1] -= 0.5; e[3] = e[1] + 1.0; }
}

/* world -> pixels: px = ox + (x - e0) k, py = oy + (e3 - y) k (y up in the world). */
typedef struct psimp__svg_map { double e0, e3, k, ox, oy; } psimp__svg_map;

static void psimp__svg_point(psimp_svg_writer *w, const psimp__svg_map *m, double x, double y)
{
    psimp__svg_num(w, m->ox + (x - m->e0) * m->k);
    psimp__svg_puts(w, ",");
    psimp__svg_num(w, m->oy + (m->e3 - y) * m->k);
}

static const unsigned char psimp__svg_palette[8][3] = {
    {0xc6, 0xdb, 0xef}, {0xfd, 0xd9, 0xb4}, {0xcd, 0xeb, 0xc5}, {0xf9, 0xcc, 0xcc},
    {0xdc, 0xd6, 0xec}, {0xf3, 0xe8, 0xc0}, {0xcc, 0xec, 0xee}, {0xf1, 0xd3, 0xe6}};

/* Greedy colouring: each face takes the first palette entry unused by its already coloured
 * neighbours, searching from a face-dependent start so that the colours spread. */
static unsigned char *psimp__svg_face_colours(const psimp_partition *p, void *ctx)
{
    size_t f;
    unsigned char *c = PSIMP__CAST(unsigned char *, psimp__alloc(ctx, p->face_count ? p->face_count : 1));
    if (!c) return NULL;
    for (f = 0; f < p->face_count; ++f) {
        unsigned used = 0, i, start = (unsigned)((f * 3) % 8);
        psimp_index k;
        for (k = 0; k < p->faces[f].count; ++k) {
            psimp_index t = p->halfedges[p->faces[f].first + k].twin, g;
            if (t == PSIMP_NONE) continue;
            g = p->halfedges[t].face;
            if (g < f) used |= 1u << c[g];
        }
        c[f] = (unsigned char)start;
        for (i = 0; i < 8; ++i)
            if (!(used & (1u << ((start + i) % 8)))) { c[f] = (unsigned char)((start + i) % 8); break; }
    }
    return c;
}

static void psimp__svg_value_colour(double v, unsigned char rgb[3])
{
    if (!psimp__isfinite(v)) { rgb[0] = rgb[1] = rgb[2] = 0xcc; return; }
    if (v < 0.0) v = 0.0;
    if (v > 1.0) v = 1.0;
    rgb[0] = (unsigned char)floor(255.0 - 40.0 * v + 0.5);
    rgb[1] = (unsigned char)floor(255.0 - 207.0 * v + 0.5);
    rgb[2] = (unsigned char)floor(255.0 - 216.0 * v + 0.5);
}

static void psimp__svg_faces(psimp_svg_writer *w, const psimp_partition *p, const psimp__svg_map *m,
                             const unsigned char *colours, const psimp_svg_options *o)
{
    size_t f;
    psimp__svg_puts(w, "<g stroke=\"#333\" stroke-linejoin=\"round\"");
    psimp__svg_attr(w, "stroke-width", o->stroke_px);
    psimp__svg_puts(w, ">\n");
    for (f = 0; f < p->face_count; ++f) {
        psimp_index k;
        unsigned char rgb[3];
        if (o->face_values) psimp__svg_value_colour(o->face_values[f], rgb);
        else memcpy(rgb, psimp__svg_palette[colours[f]], 3);
        psimp__svg_puts(w, "<polygon fill=\"");
        psimp__svg_rgb(w, rgb);
        psimp__svg_puts(w, "\" points=\"");
        for (k = 0; k < p->faces[f].count; ++k) {
            const psimp_partition_vertex *v = &p->vertices[p->halfedges[p->faces[f].first + k].origin];
            psimp_vec2 n, q;
            n.x = v->x; n.y = v->y;
            q = psimp_frame_to_world(&p->frame, n);
            if (k) psimp__svg_puts(w, " ");
            psimp__svg_point(w, m, q.x, q.y);
        }
        psimp__svg_puts(w, "\"/>\n");
    }
    psimp__svg_puts(w, "</g>\n");
}

static void psimp__svg_segments(psimp_svg_writer *w, const psimp_partition *p, const psimp__svg_map *m,
                                const psimp_svg_options *o)
{
    size_t i;
    if (!p->segment_count) return;
    psimp__svg_puts(w, "<path fill=\"none\" stroke=\"#d62728\" stroke-linecap=\"round\"");
    psimp__svg_attr(w, "stroke-width", 2.5 * o->stroke_px);
    psimp__svg_puts(w, " d=\"");
    for (i = 0; i < p->segment_count; ++i) {
        const psimp_segment2 *s = &p->segments[i];
        psimp__svg_puts(w, i ? " M" : "M");
        psimp__svg_point(w, m, s->x0, s->y0);
        psimp__svg_puts(w, " L");
        psimp__svg_point(w, m, s->x1, s->y1);
    }
    psimp__svg_puts(w, "\"/>\n");
}

/* One histogram panel: bars of `bins` scaled to the largest, and `highlight` drawn darker at the
 * foot of bin 0 (the exactly orthogonal pairs). */
typedef struct psimp__svg_hist {
    double x, y, w, h, fs, range;
    const size_t *bins;
    size_t n, highlight;
    const char *title, *unit, *fill;
} psimp__svg_hist;

static void psimp__svg_hist_labels(psimp_svg_writer *w, const psimp__svg_hist *g, double px0, double px1,
                                   double py0, double py1, size_t top)
{
    int dec = g->range >= 100.0 ? 0 : g->range >= 10.0 ? 1 : 2, i;
    static const char *anchors[3] = {"start", "middle", "end"};
    psimp__svg_text_open(w, px0 - 0.3 * g->fs, py1, 0.85 * g->fs, "end");
    psimp__svg_puts(w, "0</text>\n");
    psimp__svg_text_open(w, px0 - 0.3 * g->fs, py0 + 0.8 * g->fs, 0.85 * g->fs, "end");
    psimp__svg_uint(w, top);
    psimp__svg_puts(w, "</text>\n");
    for (i = 0; i < 3; ++i) {
        psimp__svg_text_open(w, px0 + (px1 - px0) * 0.5 * i, py1 + 1.1 * g->fs, 0.85 * g->fs, anchors[i]);
        psimp__svg_numd(w, g->range * 0.5 * i, dec);
        if (i == 2) psimp__svg_puts(w, g->unit);
        psimp__svg_puts(w, "</text>\n");
    }
}

static void psimp__svg_hist_draw(psimp_svg_writer *w, const psimp__svg_hist *g)
{
    double px0 = g->x + 3.0 * g->fs, px1 = g->x + g->w - 0.6 * g->fs;
    double py0 = g->y + 1.9 * g->fs, py1 = g->y + g->h - 1.8 * g->fs, bw, hh = py1 - py0;
    size_t i, top = 0;
    for (i = 0; i < g->n; ++i) if (g->bins[i] > top) top = g->bins[i];
    bw = (px1 - px0) / (double)(g->n ? g->n : 1);
    psimp__svg_puts(w, "<g>\n");
    psimp__svg_text_open(w, g->x + 0.5 * g->w, g->y + 1.1 * g->fs, g->fs, "middle");
    psimp__svg_puts(w, g->title);
    psimp__svg_puts(w, "</text>\n");
    psimp__svg_rect(w, px0, py0, px1 - px0, hh, "#f7f7f7");
    for (i = 0; i < g->n && top > 0; ++i) {
        double bh = hh * (double)g->bins[i] / (double)top;
        if (g->bins[i] == 0) continue;
        psimp__svg_rect(w, px0 + bw * (double)i + 0.1 * bw, py1 - bh, 0.8 * bw, bh, g->fill);
        if (i == 0 && g->highlight > 0) {
            double eh = hh * (double)g->highlight / (double)top;
            psimp__svg_rect(w, px0 + 0.1 * bw, py1 - eh, 0.8 * bw, eh, "#1b3a6b");
        }
    }
    psimp__svg_puts(w, "<path fill=\"none\" stroke=\"#444\" stroke-width=\"0.8\" d=\"M");
    psimp__svg_num(w, px0); psimp__svg_puts(w, " "); psimp__svg_num(w, py0);
    psimp__svg_puts(w, " V"); psimp__svg_num(w, py1);
    psimp__svg_puts(w, " H"); psimp__svg_num(w, px1);
    psimp__svg_puts(w, "\"/>\n");
    psimp__svg_hist_labels(w, g, px0, px1, py0, py1, top);
    psimp__svg_puts(w, "</g>\n");
}

static void psimp__svg_counts(psimp_svg_writer *w, const psimp_partition *p, const psimp_partition_stats *st,
                              double x, double y, double fs)
{
    psimp__svg_text_open(w, x, y, fs, NULL);
    psimp__svg_puts(w, "lines "); psimp__svg_uint(w, st->line_count);
    psimp__svg_puts(w, " \xc2\xb7 vertices "); psimp__svg_uint(w, st->vertex_count);
    psimp__svg_puts(w, " \xc2\xb7 edges "); psimp__svg_uint(w, st->edge_count);
    psimp__svg_puts(w, " \xc2\xb7 faces "); psimp__svg_uint(w, st->face_count);
    psimp__svg_puts(w, " \xc2\xb7 orthogonal pairs "); psimp__svg_uint(w, st->orthogonal_count);
    psimp__svg_puts(w, " of "); psimp__svg_uint(w, st->pair_count);
    if (p->segment_count) { psimp__svg_puts(w, " \xc2\xb7 segments "); psimp__svg_uint(w, p->segment_count); }
    psimp__svg_puts(w, "</text>\n");
}

/* Everything the partition picture needs, computed before anything is written. */
typedef struct psimp__svg_pdata {
    psimp__svg_layout L;
    psimp_partition_stats st;
    unsigned char *colours;
    size_t *bins;             /* angle bins, then length bins */
    size_t nbins;
} psimp__svg_pdata;

static void psimp__svg_pdata_free(psimp__svg_pdata *d, const psimp_partition *p, void *ctx)
{
    psimp__free(ctx, d->colours, p->face_count ? p->face_count : 1);
    psimp__free(ctx, d->bins, d->nbins * sizeof(size_t));
    d->colours = NULL; d->bins = NULL;
}

static psimp_result psimp__svg_pdata_make(psimp__svg_pdata *d, const psimp_partition *p, const psimp_svg_options *o)
{
    psimp_result r;
    size_t na = (size_t)o->angle_bins;
    memset(d, 0, sizeof(*d));
    r = psimp__svg_check_partition(p);
    if (r != PSIMP_OK) return r;
    d->nbins = na + (size_t)o->length_bins;
    d->bins = PSIMP__CAST(size_t *, psimp__calloc_array(o->alloc_ctx, d->nbins, sizeof(size_t)));
    if (!o->face_values) d->colours = psimp__svg_face_colours(p, o->alloc_ctx);
    if (!d->bins || (!o->face_values && !d->colours)) r = PSIMP_ERR_OUT_OF_MEMORY;
    if (r == PSIMP_OK)
        r = psimp_partition_histograms(p, d->bins, na, 90.0, d->bins + na, (size_t)o->length_bins, 0.0,
                                       o->alloc_ctx, &d->st);
    if (r == PSIMP_OK && o->progress && o->progress(o->progress_user, "svg", 0.0)) r = PSIMP_ERR_CANCELLED;
    if (r != PSIMP_OK) psimp__svg_pdata_free(d, p, o->alloc_ctx);
    return r;
}

static void psimp__svg_title(psimp_svg_writer *w, const psimp_svg_options *o, const psimp__svg_layout *L,
                             double x, double y)
{
    if (!o->title) return;
    psimp__svg_puts(w, "<text font-weight=\"bold\"");
    psimp__svg_attr(w, "x", x + L->pad);
    psimp__svg_attr(w, "y", y + 1.45 * L->fs);
    psimp__svg_attr(w, "font-size", 1.2 * L->fs);
    psimp__svg_puts(w, ">");
    psimp__svg_escaped(w, o->title);
    psimp__svg_puts(w, "</text>\n");
}

static void psimp__svg_partition_hists(psimp_svg_writer *w, const psimp__svg_pdata *d, const psimp_svg_options *o,
                                       double x, double y, double width)
{
    psimp__svg_hist g;
    const psimp__svg_layout *L = &d->L;
    g.w = 0.5 * (width - 3.0 * L->pad);
    g.h = L->hist_h - L->pad;
    g.y = y;
    g.fs = L->fs;
    g.x = x + L->pad;
    g.bins = d->bins; g.n = (size_t)o->angle_bins; g.range = d->st.angle_range_degrees;
    g.highlight = d->st.orthogonal_count;
    g.title = "angle deviation from 90\xc2\xb0 (dark: &lt; 1e-4\xc2\xb0)"; g.unit = "\xc2\xb0"; g.fill = "#7ea6d8";
    psimp__svg_hist_draw(w, &g);
    g.x = x + 2.0 * L->pad + g.w;
    g.bins = d->bins + o->angle_bins; g.n = (size_t)o->length_bins; g.range = d->st.length_range;
    g.highlight = 0;
    g.title = "edge length"; g.unit = " m"; g.fill = "#8cc084";
    psimp__svg_hist_draw(w, &g);
}

PSIMP_API psimp_result psimp_svg_partition_at(psimp_svg_writer *w, const psimp_partition *p,
                                              double x, double y, double width, double height,
                                              const psimp_svg_options *opt)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp__svg_pdata d;
    psimp__svg_map m;
    psimp_result r;
    double e[4], aw, ah, k;
    if ((r = psimp__svg_ready(w)) != PSIMP_OK) return r;
    if (!p || !psimp__isfinite(x) || !psimp__isfinite(y) || !(width > 0.0) || !(height > 0.0) ||
        !psimp__isfinite(width) || !psimp__isfinite(height))
        return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_pdata_make(&d, p, &o);
    if (r != PSIMP_OK) return r;
    d.L = psimp__svg_layout_for(width, &o, 1);
    psimp__svg_extent(p, e);
    aw = width - 2.0 * d.L.pad;
    ah = height - d.L.title_h - d.L.counts_h - d.L.hist_h - 2.0 * d.L.pad;
    if (aw < 1.0) aw = 1.0;
    if (ah < 1.0) ah = 1.0;
    k = aw / (e[2] - e[0]);
    if (ah / (e[3] - e[1]) < k) k = ah / (e[3] - e[1]);
    m.e0 = e[0]; m.e3 = e[3]; m.k = k;
    m.ox = x + d.L.pad + 0.5 * (aw - (e[2] - e[0]) * k);
    m.oy = y + d.L.title_h + d.L.pad + 0.5 * (ah - (e[3] - e[1]) * k);
    psimp__svg_puts(w, "<g>\n");
    psimp__svg_title(w, &o, &d.L, x, y);
    psimp__svg_faces(w, p, &m, d.colours, &o);
    if (o.draw_segments) psimp__svg_segments(w, p, &m, &o);
    if (o.draw_counts)
        psimp__svg_counts(w, p, &d.st, x + d.L.pad, y + height - d.L.hist_h - 0.55 * d.L.counts_h, 0.95 * d.L.fs);
    if (o.draw_histograms) psimp__svg_partition_hists(w, &d, &o, x, y + height - d.L.hist_h, width);
    psimp__svg_puts(w, "</g>\n");
    psimp__svg_pdata_free(&d, p, o.alloc_ctx);
    return w->status;
}

PSIMP_API double psimp_svg_partition_height(const psimp_partition *p, const psimp_svg_options *opt, double width_px)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp__svg_layout L;
    double e[4], W = width_px > 0.0 && psimp__isfinite(width_px) ? width_px : o.width_px;
    if (!p || psimp__svg_check_partition(p) != PSIMP_OK) return 0.0;
    L = psimp__svg_layout_for(W, &o, 1);
    psimp__svg_extent(p, e);
    return floor(L.title_h + 2.0 * L.pad + (W - 2.0 * L.pad) * (e[3] - e[1]) / (e[2] - e[0]) + L.counts_h +
                 L.hist_h + 0.999);
}

/* ---- documents ---- */

PSIMP_API psimp_result psimp_svg_begin(psimp_svg_writer *w, psimp_write_fn write, void *user,
                                       double width_px, double height_px)
{
    if (!w) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(w, 0, sizeof(*w));
    w->status = PSIMP_ERR_INVALID_ARGUMENT;
    if (!write || !(width_px > 0.0) || !(height_px > 0.0) || !psimp__isfinite(width_px) ||
        !psimp__isfinite(height_px))
        return PSIMP_ERR_INVALID_ARGUMENT;
    w->write = write;
    w->user = user;
    w->status = PSIMP_OK;
    psimp__svg_puts(w, "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\"");
    psimp__svg_attr(w, "width", width_px);
    psimp__svg_attr(w, "height", height_px);
    psimp__svg_puts(w, " viewBox=\"0 0 ");
    psimp__svg_num(w, width_px);
    psimp__svg_puts(w, " ");
    psimp__svg_num(w, height_px);
    psimp__svg_puts(w, "\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" fill=\"#222\">\n");
    psimp__svg_puts(w, "<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>\n");
    return w->status;
}

PSIMP_API psimp_result psimp_svg_text(psimp_svg_writer *w, double x, double y, double size_px, const char *text)
{
    psimp_result r = psimp__svg_ready(w);
    if (r != PSIMP_OK) return r;
    if (!text || !psimp__isfinite(x) || !psimp__isfinite(y) || !psimp__isfinite(size_px) || size_px < 0.0)
        return PSIMP_ERR_INVALID_ARGUMENT;
    psimp__svg_text_open(w, x, y, size_px > 0.0 ? size_px : 12.0, NULL);
    psimp__svg_escaped(w, text);
    psimp__svg_puts(w, "</text>\n");
    return w->status;
}

PSIMP_API psimp_result psimp_svg_end(psimp_svg_writer *w)
{
    psimp_result r = psimp__svg_ready(w);
    if (r != PSIMP_OK) return r;
    psimp__svg_puts(w, "</svg>\n");
    psimp__svg_flush(w);
    return w->status;
}

PSIMP_API psimp_result psimp_svg_partition(const psimp_partition *p, const psimp_svg_options *opt,
                                           psimp_write_fn write, void *user)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp_svg_writer w;
    psimp_result r;
    double h;
    if (!p || !write) return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_check_partition(p);
    if (r != PSIMP_OK) return r;
    h = psimp_svg_partition_height(p, &o, o.width_px);
    r = psimp_svg_begin(&w, write, user, o.width_px, h);
    if (r == PSIMP_OK) r = psimp_svg_partition_at(&w, p, 0.0, 0.0, o.width_px, h, &o);
    if (r == PSIMP_OK) r = psimp_svg_end(&w);
    return r;
}

/* ---- the mesh picture ---- */

/* Orthographic view: screen right r, screen up u, towards the viewer v (depth grows nearer). */
typedef struct psimp__svg_view {
    double r[3], u[3], v[3], c[3];  /* c: centre of the referenced vertices' bounding box */
    double s0[2], s1[2];            /* projected bounding box (r, u) */
} psimp__svg_view;

static psimp_result psimp__svg_check_mesh(const psimp_mesh *m)
{
    size_t f, k;
    if ((m->vertex_count && !m->positions) || (m->face_count && (!m->face_offsets || !m->face_indices)) ||
        (m->group_count && !m->groups))
        return PSIMP_ERR_INVALID_ARGUMENT;
    for (f = 0; f < m->face_count; ++f) {
        if (m->face_offsets[f] > m->face_offsets[f + 1]) return PSIMP_ERR_INVALID_ARGUMENT;
        if (m->face_group && m->face_group[f] != PSIMP_NONE && m->face_group[f] >= m->group_count)
            return PSIMP_ERR_INVALID_ARGUMENT;
        for (k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k) {
            const double *q;
            if (m->face_indices[k] >= m->vertex_count) return PSIMP_ERR_INVALID_ARGUMENT;
            q = m->positions + 3 * (size_t)m->face_indices[k];
            if (!psimp__isfinite(q[0]) || !psimp__isfinite(q[1]) || !psimp__isfinite(q[2])) return PSIMP_ERR_NONFINITE;
        }
    }
    return PSIMP_OK;
}

static void psimp__svg_project(const psimp__svg_view *vw, const double *q, double out[3])
{
    double d[3];
    d[0] = q[0] - vw->c[0]; d[1] = q[1] - vw->c[1]; d[2] = q[2] - vw->c[2];
    out[0] = d[0] * vw->r[0] + d[1] * vw->r[1] + d[2] * vw->r[2];
    out[1] = d[0] * vw->u[0] + d[1] * vw->u[1] + d[2] * vw->u[2];
    out[2] = d[0] * vw->v[0] + d[1] * vw->v[1] + d[2] * vw->v[2];
}

/* The view of opt's azimuth and elevation, and the projected bounds of the mesh (checked). */
static void psimp__svg_view_make(const psimp_mesh *m, const psimp_svg_options *o, psimp__svg_view *vw)
{
    double az = o->azimuth_degrees * (PSIMP__SVG_PI / 180.0), el = o->elevation_degrees * (PSIMP__SVG_PI / 180.0);
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0}, s[3];
    size_t k, n = m->face_count ? m->face_offsets[m->face_count] : 0, i, first = 1;
    vw->v[0] = cos(el) * cos(az); vw->v[1] = cos(el) * sin(az); vw->v[2] = sin(el);
    vw->r[0] = -sin(az); vw->r[1] = cos(az); vw->r[2] = 0.0;
    vw->u[0] = -sin(el) * cos(az); vw->u[1] = -sin(el) * sin(az); vw->u[2] = cos(el);
    for (k = m->face_offsets ? m->face_offsets[0] : 0; k < n; ++k, first = 0) {
        const double *q = m->positions + 3 * (size_t)m->face_indices[k];
        for (i = 0; i < 3; ++i) {
            if (first || q[i] < lo[i]) lo[i] = q[i];
            if (first || q[i] > hi[i]) hi[i] = q[i];
        }
    }
    for (i = 0; i < 3; ++i) vw->c[i] = 0.5 * (lo[i] + hi[i]);
    vw->s0[0] = vw->s0[1] = vw->s1[0] = vw->s1[1] = 0.0;
    for (k = m->face_offsets ? m->face_offsets[0] : 0, first = 1; k < n; ++k, first = 0) {
        psimp__svg_project(vw, m->positions + 3 * (size_t)m->face_indices[k], s);
        for (i = 0; i < 2; ++i) {
            if (first || s[i] < vw->s0[i]) vw->s0[i] = s[i];
            if (first || s[i] > vw->s1[i]) vw->s1[i] = s[i];
        }
    }
    for (i = 0; i < 2; ++i)
        if (!(vw->s1[i] > vw->s0[i])) { vw->s0[i] -= 0.5; vw->s1[i] = vw->s0[i] + 1.0; }
}

static int psimp__svg_face_kind(const psimp_mesh *m, size_t f)
{
    if (!m->face_group || m->face_group[f] == PSIMP_NONE) return PSIMP_SURFACE_NONE;
    return m->groups[m->face_group[f]].kind;
}

typedef struct psimp__svg_mface {
    double depth;
    psimp_index face;
    int layer;                  /* 0: ground, drawn first when seen from above; 1: the rest */
    unsigned char rgb[3];
} psimp__svg_mface;

static int psimp__svg_mface_cmp(const void *a, const void *b, void *ctx)
{
    const psimp__svg_mface *x = PSIMP__CAST(const psimp__svg_mface *, a);
    const psimp__svg_mface *y = PSIMP__CAST(const psimp__svg_mface *, b);
    (void)ctx;
    if (x->layer != y->layer) return x->layer < y->layer ? -1 : 1;
    if (x->depth != y->depth) return x->depth < y->depth ? -1 : 1;
    return 0;
}

/* Fills rec for face f; returns 0 when the face is degenerate or culled. Newell normal, Lambert
 * shading with a fixed light from the south-west, high up. */
static int psimp__svg_mface_make(const psimp_mesh *m, const psimp__svg_view *vw, const psimp_svg_options *o,
                                 size_t f, psimp__svg_mface *rec)
{
    static const unsigned char base[4][3] = {{200, 190, 170}, {184, 92, 70}, {226, 224, 218}, {160, 178, 150}};
    static const double light[3] = {-0.3714, -0.5571, 0.7428}; /* (-2, -3, 4) normalized */
    double nrm[3] = {0, 0, 0}, depth = 0.0, len, ndv, lam, s[3];
    size_t a = m->face_offsets[f], b = m->face_offsets[f + 1], k, i;
    int kind = psimp__svg_face_kind(m, f);
    if (b - a < 3) return 0;
    for (k = a; k < b; ++k) {
        const double *p0 = m->positions + 3 * (size_t)m->face_indices[k];
        const double *p1 = m->positions + 3 * (size_t)m->face_indices[k + 1 < b ? k + 1 : a];
        double d0[3], d1[3];
        for (i = 0; i < 3; ++i) { d0[i] = p0[i] - vw->c[i]; d1[i] = p1[i] - vw->c[i]; }
        nrm[0] += (d0[1] - d1[1]) * (d0[2] + d1[2]);
        nrm[1] += (d0[2] - d1[2]) * (d0[0] + d1[0]);
        nrm[2] += (d0[0] - d1[0]) * (d0[1] + d1[1]);
        psimp__svg_project(vw, p0, s);
        depth += s[2];
    }
    len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    if (!(len > 0.0) || !psimp__isfinite(len)) return 0;
    for (i = 0; i < 3; ++i) nrm[i] /= len;
    ndv = nrm[0] * vw->v[0] + nrm[1] * vw->v[1] + nrm[2] * vw->v[2];
    if (ndv <= 1e-9 && !o->draw_backfaces) return 0; /* edge-on counts as turned away */
    if (ndv < 0.0) for (i = 0; i < 3; ++i) nrm[i] = -nrm[i];
    lam = nrm[0] * light[0] + nrm[1] * light[1] + nrm[2] * light[2];
    lam = 0.55 + 0.45 * (lam > 0.0 ? lam : 0.0);
    if (kind < 0 || kind > 3) kind = 0;
    for (i = 0; i < 3; ++i) rec->rgb[i] = (unsigned char)floor(base[kind][i] * lam + 0.5);
    rec->depth = depth / (double)(b - a);
    rec->face = (psimp_index)f;
    rec->layer = (kind == PSIMP_SURFACE_GROUND && o->elevation_degrees > 0.0) ? 0 : 1;
    return 1;
}

static void psimp__svg_mesh_faces(psimp_svg_writer *w, const psimp_mesh *m, const psimp__svg_view *vw,
                                  const psimp__svg_mface *recs, size_t n, const double map[3],
                                  const psimp_svg_options *o)
{
    size_t i, k;
    double s[3];
    psimp__svg_puts(w, "<g stroke=\"#333\" stroke-linejoin=\"round\"");
    psimp__svg_attr(w, "stroke-width", 0.8 * o->stroke_px);
    psimp__svg_puts(w, ">\n");
    for (i = 0; i < n; ++i) {
        size_t f = recs[i].face;
        psimp__svg_puts(w, "<polygon fill=\"");
        psimp__svg_rgb(w, recs[i].rgb);
        psimp__svg_puts(w, "\" points=\"");
        for (k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k) {
            psimp__svg_project(vw, m->positions + 3 * (size_t)m->face_indices[k], s);
            if (k > m->face_offsets[f]) psimp__svg_puts(w, " ");
            psimp__svg_num(w, map[0] + (s[0] - vw->s0[0]) * map[2]);
            psimp__svg_puts(w, ",");
            psimp__svg_num(w, map[1] + (vw->s1[1] - s[1]) * map[2]);
        }
        psimp__svg_puts(w, "\"/>\n");
    }
    psimp__svg_puts(w, "</g>\n");
}

static void psimp__svg_mesh_counts(psimp_svg_writer *w, const psimp_mesh *m, size_t drawn, double x, double y,
                                   double fs)
{
    size_t f, kinds[4] = {0, 0, 0, 0};
    for (f = 0; f < m->face_count; ++f) {
        int k = psimp__svg_face_kind(m, f);
        kinds[k >= 0 && k <= 3 ? k : 0]++;
    }
    psimp__svg_text_open(w, x, y, fs, NULL);
    psimp__svg_puts(w, "faces "); psimp__svg_uint(w, m->face_count);
    psimp__svg_puts(w, " (roof "); psimp__svg_uint(w, kinds[PSIMP_SURFACE_ROOF]);
    psimp__svg_puts(w, ", wall "); psimp__svg_uint(w, kinds[PSIMP_SURFACE_WALL]);
    psimp__svg_puts(w, ", ground "); psimp__svg_uint(w, kinds[PSIMP_SURFACE_GROUND]);
    if (kinds[0]) { psimp__svg_puts(w, ", other "); psimp__svg_uint(w, kinds[0]); }
    psimp__svg_puts(w, ") \xc2\xb7 vertices "); psimp__svg_uint(w, m->vertex_count);
    psimp__svg_puts(w, " \xc2\xb7 drawn "); psimp__svg_uint(w, drawn);
    psimp__svg_puts(w, "</text>\n");
}

/* The sorted faces to draw; *out NULL with n 0 is fine. */
static psimp_result psimp__svg_mesh_records(const psimp_mesh *m, const psimp__svg_view *vw,
                                            const psimp_svg_options *o, psimp__svg_mface **out, size_t *n)
{
    psimp__svg_mface *recs;
    size_t f;
    psimp_result r;
    *out = NULL; *n = 0;
    if (m->face_count == 0) return PSIMP_OK;
    recs = PSIMP__CAST(psimp__svg_mface *, psimp__alloc_array(o->alloc_ctx, m->face_count, sizeof(psimp__svg_mface)));
    if (!recs) return PSIMP_ERR_OUT_OF_MEMORY;
    for (f = 0; f < m->face_count; ++f)
        if (psimp__svg_mface_make(m, vw, o, f, &recs[*n])) ++*n;
    r = psimp__sort(o->alloc_ctx, recs, *n, sizeof(psimp__svg_mface), psimp__svg_mface_cmp, NULL);
    if (r != PSIMP_OK) {
        psimp__free(o->alloc_ctx, recs, m->face_count * sizeof(psimp__svg_mface));
        *n = 0;
        return r;
    }
    *out = recs;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_svg_mesh_at(psimp_svg_writer *w, const psimp_mesh *mesh,
                                         double x, double y, double width, double height,
                                         const psimp_svg_options *opt)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp__svg_layout L;
    psimp__svg_view vw;
    psimp__svg_mface *recs = NULL;
    size_t n = 0;
    psimp_result r;
    double aw, ah, map[3], ex, ey;
    if ((r = psimp__svg_ready(w)) != PSIMP_OK) return r;
    if (!mesh || !psimp__isfinite(x) || !psimp__isfinite(y) || !(width > 0.0) || !(height > 0.0) ||
        !psimp__isfinite(width) || !psimp__isfinite(height))
        return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_check_mesh(mesh);
    if (r != PSIMP_OK) return r;
    psimp__svg_view_make(mesh, &o, &vw);
    r = psimp__svg_mesh_records(mesh, &vw, &o, &recs, &n);
    if (r == PSIMP_OK && o.progress && o.progress(o.progress_user, "svg", 0.0)) r = PSIMP_ERR_CANCELLED;
    if (r == PSIMP_OK) {
        L = psimp__svg_layout_for(width, &o, 0);
        aw = width - 2.0 * L.pad;
        ah = height - L.title_h - L.counts_h - 2.0 * L.pad;
        if (aw < 1.0) aw = 1.0;
        if (ah < 1.0) ah = 1.0;
        ex = vw.s1[0] - vw.s0[0]; ey = vw.s1[1] - vw.s0[1];
        map[2] = aw / ex < ah / ey ? aw / ex : ah / ey;
        map[0] = x + L.pad + 0.5 * (aw - ex * map[2]);
        map[1] = y + L.title_h + L.pad + 0.5 * (ah - ey * map[2]);
        psimp__svg_puts(w, "<g>\n");
        psimp__svg_title(w, &o, &L, x, y);
        psimp__svg_mesh_faces(w, mesh, &vw, recs, n, map, &o);
        if (o.draw_counts) psimp__svg_mesh_counts(w, mesh, n, x + L.pad, y + height - 0.55 * L.counts_h, 0.95 * L.fs);
        psimp__svg_puts(w, "</g>\n");
        r = w->status;
    }
    psimp__free(o.alloc_ctx, recs, mesh->face_count * sizeof(psimp__svg_mface));
    return r;
}

PSIMP_API double psimp_svg_mesh_height(const psimp_mesh *mesh, const psimp_svg_options *opt, double width_px)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp__svg_layout L;
    psimp__svg_view vw;
    double W = width_px > 0.0 && psimp__isfinite(width_px) ? width_px : o.width_px;
    if (!mesh || psimp__svg_check_mesh(mesh) != PSIMP_OK) return 0.0;
    L = psimp__svg_layout_for(W, &o, 0);
    psimp__svg_view_make(mesh, &o, &vw);
    return floor(L.title_h + 2.0 * L.pad + (W - 2.0 * L.pad) * (vw.s1[1] - vw.s0[1]) / (vw.s1[0] - vw.s0[0]) +
                 L.counts_h + 0.999);
}

PSIMP_API psimp_result psimp_svg_mesh(const psimp_mesh *mesh, const psimp_svg_options *opt,
                                      psimp_write_fn write, void *user)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp_svg_writer w;
    psimp_result r;
    double h;
    if (!mesh || !write) return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_check_mesh(mesh);
    if (r != PSIMP_OK) return r;
    h = psimp_svg_mesh_height(mesh, &o, o.width_px);
    r = psimp_svg_begin(&w, write, user, o.width_px, h);
    if (r == PSIMP_OK) r = psimp_svg_mesh_at(&w, mesh, 0.0, 0.0, o.width_px, h, &o);
    if (r == PSIMP_OK) r = psimp_svg_end(&w);
    return r;
}

#ifndef POLYSIMP_NO_STDIO
static int psimp__svg_file_write(void *user, const void *data, size_t size)
{
    return fwrite(data, 1, size, PSIMP__CAST(FILE *, user)) == size ? 0 : 1;
}

PSIMP_API psimp_result psimp_svg_partition_save(const char *path, const psimp_partition *p, const psimp_svg_options *opt)
{
    FILE *f;
    psimp_result r;
    if (!p || !path) return PSIMP_ERR_INVALID_ARGUMENT;
    f = fopen(path, "wb");
    if (!f) return PSIMP_ERR_IO;
    r = psimp_svg_partition(p, opt, psimp__svg_file_write, f);
    if (fclose(f) != 0 && r == PSIMP_OK) r = PSIMP_ERR_IO;
    return r;
}

PSIMP_API psimp_result psimp_svg_mesh_save(const char *path, const psimp_mesh *mesh, const psimp_svg_options *opt)
{
    FILE *f;
    psimp_result r;
    if (!mesh || !path) return PSIMP_ERR_INVALID_ARGUMENT;
    f = fopen(path, "wb");
    if (!f) return PSIMP_ERR_IO;
    r = psimp_svg_mesh(mesh, opt, psimp__svg_file_write, f);
    if (fclose(f) != 0 && r == PSIMP_OK) r = PSIMP_ERR_IO;
    return r;
}
#endif

/* =========================================================================
 * >>pipeline   psimp_reconstruct: the whole pipeline in one call          [impl]
 * =========================================================================
 * The stages run in order with one allocation context and one progress callback; the first
 * error stops the run and names its stage, except a simplification that fails for another
 * reason than memory or a cancel: the run goes on with the partition it left (report says so).
 * Every loop inside the stages is bounded (their own limits); the progress callback can cancel. */

PSIMP_API psimp_reconstruct_options psimp_reconstruct_options_default(void)
{
    psimp_reconstruct_options o;
    memset(&o, 0, sizeof o);
    o.planes = psimp_plane_options_default();
    o.segments = psimp_segment_options_default();
    o.kinetic = psimp_kinetic_options_default();
    o.simplify = psimp_simplify_options_default();
    o.simplify.epsilon = 0.0; /* from the point spacing: psimp_reconstruct_epsilon */
    o.lift = psimp_lift_options_default();
    return o;
}

PSIMP_API double psimp_reconstruct_epsilon(const psimp_planes *planes, double epsilon)
{
    if (epsilon > 0.0) return epsilon;
    if (planes && planes->spacing > 0.0 && psimp__isfinite(planes->spacing))
        return PSIMP_RECONSTRUCT_EPSILON_SPACINGS * planes->spacing;
    return psimp_simplify_options_default().epsilon;
}

PSIMP_API psimp_result psimp_lift_from_detection(const psimp_pointcloud *cloud, const psimp_planes *planes,
                                                 const psimp_segment_set *segments,
                                                 const psimp_partition *partition,
                                                 const psimp_lift_options *opt, psimp_mesh *out,
                                                 psimp_lift_report *report)
{
    psimp_lift_input in;
    psimp_plane3 *pl = NULL;
    size_t k, n = planes ? planes->plane_count : 0;
    void *ctx = opt ? opt->alloc_ctx : NULL;
    psimp_result r;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = ctx;
    if (report) memset(report, 0, sizeof(*report));
    if (!cloud || !partition) return PSIMP_ERR_INVALID_ARGUMENT;
    if (planes && planes->labels && planes->point_count != cloud->count) return PSIMP_ERR_INVALID_ARGUMENT;
    if (n) {
        pl = PSIMP__CAST(psimp_plane3 *, psimp__alloc_array(ctx, n, sizeof(psimp_plane3)));
        if (!pl) return PSIMP_ERR_OUT_OF_MEMORY;
        for (k = 0; k < n; ++k) pl[k] = planes->planes[k].plane;
    }
    memset(&in, 0, sizeof in);
    in.partition = partition;
    in.point_count = cloud->count;
    in.xyz = cloud->xyz;
    in.point_planes = planes ? planes->labels : NULL;
    in.plane_count = n;
    in.planes = pl;
    if (segments && segments->facade_likelihood && segments->count == partition->segment_count)
        in.segment_facade = segments->facade_likelihood;
    r = psimp_lift(&in, opt, out, report);
    psimp__free(ctx, pl, n * sizeof(psimp_plane3));
    return r;
}

PSIMP_API double psimp_reconstruct_box_margin(const psimp_pointcloud *cloud, const psimp_segment_set *segments,
                                              double margin)
{
    double sb[4] = {1e300, 1e300, -1e300, -1e300}, cb[4] = {1e300, 1e300, -1e300, -1e300}, need = 0.0, diag;
    size_t i;
    if (margin > 0.0 || !cloud || !segments || !segments->count || !cloud->count || !cloud->xyz) return margin;
    for (i = 0; i < segments->count; ++i) {
        const psimp_segment2 *g = &segments->segments[i];
        if (g->x0 < sb[0]) sb[0] = g->x0;
        if (g->x1 < sb[0]) sb[0] = g->x1;
        if (g->y0 < sb[1]) sb[1] = g->y0;
        if (g->y1 < sb[1]) sb[1] = g->y1;
        if (g->x0 > sb[2]) sb[2] = g->x0;
        if (g->x1 > sb[2]) sb[2] = g->x1;
        if (g->y0 > sb[3]) sb[3] = g->y0;
        if (g->y1 > sb[3]) sb[3] = g->y1;
    }
    for (i = 0; i < cloud->count; ++i) {
        double x = cloud->xyz[3 * i], y = cloud->xyz[3 * i + 1];
        if (!psimp__isfinite(x) || !psimp__isfinite(y)) continue;
        if (x < cb[0]) cb[0] = x;
        if (y < cb[1]) cb[1] = y;
        if (x > cb[2]) cb[2] = x;
        if (y > cb[3]) cb[3] = y;
    }
    diag = sqrt((sb[2] - sb[0]) * (sb[2] - sb[0]) + (sb[3] - sb[1]) * (sb[3] - sb[1]));
    if (sb[0] - cb[0] > need) need = sb[0] - cb[0];
    if (sb[1] - cb[1] > need) need = sb[1] - cb[1];
    if (cb[2] - sb[2] > need) need = cb[2] - sb[2];
    if (cb[3] - sb[3] > need) need = cb[3] - sb[3];
    need += 0.01 * diag + 0.1;
    return need > 0.05 * diag ? need : 0.0;
}

static void psimp__pipeline_counts(const psimp_partition *p, size_t *lines, size_t *vertices, size_t *edges,
                                   size_t *faces)
{
    *lines = p->line_count;
    *vertices = p->vertex_count;
    *edges = psimp_partition_edge_count(p);
    *faces = p->face_count;
}

PSIMP_API psimp_result psimp_reconstruct(const psimp_pointcloud *cloud, const psimp_reconstruct_options *opt,
                                         psimp_mesh *out, psimp_reconstruct_report *report)
{
    psimp_reconstruct_options o = opt ? *opt : psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_planes planes;
    psimp_segment_set segs;
    psimp_partition part;
    psimp_result r;
    size_t i;
    memset(&rep, 0, sizeof rep);
    memset(&planes, 0, sizeof planes);
    memset(&segs, 0, sizeof segs);
    memset(&part, 0, sizeof part);
    if (report) memset(report, 0, sizeof(*report));
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = o.alloc_ctx;
    if (!cloud) return PSIMP_ERR_INVALID_ARGUMENT;
    o.planes.alloc_ctx = o.segments.alloc_ctx = o.kinetic.alloc_ctx = o.alloc_ctx;
    o.simplify.alloc_ctx = o.lift.alloc_ctx = o.alloc_ctx;
#define PSIMP__PIPE_PROGRESS(s) do { if (!(s).progress) { (s).progress = o.progress; (s).progress_user = o.progress_user; } } while (0)
    PSIMP__PIPE_PROGRESS(o.planes);
    PSIMP__PIPE_PROGRESS(o.segments);
    PSIMP__PIPE_PROGRESS(o.kinetic);
    PSIMP__PIPE_PROGRESS(o.simplify);
    PSIMP__PIPE_PROGRESS(o.lift);
#undef PSIMP__PIPE_PROGRESS
    rep.points = cloud->count;
    rep.failed_stage = "planes";
    if ((r = psimp_planes_detect(cloud, &o.planes, &planes)) != PSIMP_OK) goto done;
    rep.planes = planes.plane_count;
    for (i = 0; i < planes.point_count; ++i) rep.unassigned_points += planes.labels[i] < 0;
    rep.failed_stage = "segments";
    if ((r = psimp_segments_extract(cloud, &planes, &o.segments, &segs)) != PSIMP_OK) goto done;
    rep.segments = segs.count;
    rep.failed_stage = "kinetic";
    o.kinetic.box_margin = psimp_reconstruct_box_margin(cloud, &segs, o.kinetic.box_margin);
    if ((r = psimp_kinetic_partition(segs.segments, segs.count, &o.kinetic, &part, NULL)) != PSIMP_OK) goto done;
    psimp__pipeline_counts(&part, &rep.kinetic_lines, &rep.kinetic_vertices, &rep.kinetic_edges, &rep.kinetic_polygons);
    if (!o.no_simplify) {
        rep.failed_stage = "simplify";
        o.simplify.epsilon = psimp_reconstruct_epsilon(&planes, o.simplify.epsilon);
        r = psimp_simplify(&part, &o.simplify, &rep.simplify);
        if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_CANCELLED) goto done;
        /* any other failure leaves a valid partition (or the input, untouched): lift that */
        rep.simplify_result = r;
        rep.simplified = r == PSIMP_OK;
        r = PSIMP_OK;
    }
    psimp__pipeline_counts(&part, &rep.lines_out, &rep.vertices_out, &rep.edges_out, &rep.polygons_out);
    rep.orthogonal_pairs = psimp_partition_count_orthogonal(&part, 1e-4);
    rep.failed_stage = "lift";
    if ((r = psimp_lift_from_detection(cloud, &planes, &segs, &part, &o.lift, out, &rep.lift)) != PSIMP_OK) goto done;
    rep.faces = out->face_count;
    rep.failed_stage = NULL;
done:
    psimp_partition_free(&part);
    psimp_segment_set_free(&segs);
    psimp_planes_free(&planes);
    if (r != PSIMP_OK) {
        psimp_mesh_free(out);
        memset(out, 0, sizeof(*out));
        out->alloc_ctx = o.alloc_ctx;
    }
    if (report) *report = rep;
    return r;
}


#endif /* POLYSIMP_IMPLEMENTATION */

/*
   HISTORY
     0.1.0  2026-12-15  first release: kinetic partition, simplification, point-cloud front end,
                        graph-cut lift, readers and writers, SVG.

   LICENSE (MIT)
   Copyright (c) 2026 the polysimp authors

   Permission is hereby granted, free of charge, to any person obtaining a copy of this software
   and associated documentation files (the "Software"), to deal in the Software without
   restriction, including without limitation the rights to use, copy, modify, merge, publish,
   distribute, sublicense, and/or sell copies of the Software, and to permit persons to whom the
   Software is furnished to do so, subject to the following conditions:

   The above copyright notice and this permission notice shall be included in all copies or
   substantial portions of the Software.

   THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING
   BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND
   NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM,
   DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
   OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.
*/
