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
 * edge. Returns PSIMP_OK or PSIMP_ERR_INTERNAL with the first violation in `diag` (may be NULL).
 * O(n log n). */
PSIMP_API psimp_result psimp_partition_check(const psimp_partition *p, double tolerance, psimp_diag *diag);

