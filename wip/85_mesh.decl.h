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
