/* polysimp.h v0.1.0 - point clouds of cities to concise, regular 3D building models. MIT, see end of file.

   An implementation of "Simplification of 2D Polygonal Partitions via Point-line Projective
   Duality, and Application to Urban Reconstruction": planes and line segments from a point cloud,
   a kinetic partition of the plane, its simplification by Riemannian gradient descent with robust
   combinatorial merges, and a graph-cut lift to a 2.5D mesh. C99, no dependencies but libc/libm.

   QUICK START
     In exactly one C or C++ file:
         #define POLYSIMP_IMPLEMENTATION
         #include "polysimp.h"
     Everywhere else just #include "polysimp.h".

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
 * Its direction is (b, -a); its left side is a x + b y + c < 0. */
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
/* Signed distance a x + b y + c of p to a normalized line (negative on the left). */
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

/* Verifies every invariant: indices in range; faces convex and counter-clockwise; face areas sum
 * to the box area (1e-9 relative); angles around every interior vertex sum to 2 pi and to pi on
 * the box (so no two faces overlap); twins reversed and on the same line; every edge on its line
 * and every vertex on all its lines within `tolerance` (normalized units, R = 1; 0 means 1e-7);
 * Euler's formula V - E + F = 1; two lines share at most one vertex; two vertices at most one
 * edge. Returns PSIMP_OK or PSIMP_ERR_INTERNAL with the first violation in `diag` (may be NULL).
 * O(n log n). */
PSIMP_API psimp_result psimp_partition_check(const psimp_partition *p, double tolerance, psimp_diag *diag);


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
static void psimp__msort_rec(unsigned char *a, unsigned char *tmp, size_t n, size_t elem,
                             psimp__cmp_fn cmp, void *ctx)
{
    size_t half, i, j, k;
    if (n < 2) return;
    if (n <= 12) { /* insertion sort for short runs */
        for (i = 1; i < n; ++i) {
            memcpy(tmp, a + i * elem, elem);
            j = i;
            while (j > 0 && cmp(a + (j - 1) * elem, tmp, ctx) > 0) {
                memcpy(a + j * elem, a + (j - 1) * elem, elem);
                --j;
            }
            memcpy(a + j * elem, tmp, elem);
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
        if (cmp(tmp + j * elem, tmp + i * elem, ctx) < 0) memcpy(a + (k++) * elem, tmp + (j++) * elem, elem);
        else memcpy(a + (k++) * elem, tmp + (i++) * elem, elem);
    }
    while (i < half) memcpy(a + (k++) * elem, tmp + (i++) * elem, elem);
    while (j < n) memcpy(a + (k++) * elem, tmp + (j++) * elem, elem);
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
