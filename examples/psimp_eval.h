/* examples/psimp_eval.h - how close a reconstructed mesh is to its point cloud, in the figures the
 * issues state their targets in: RMS distance (3D, point to the nearest face) of the building and
 * ground classes, the fraction of building points within 0.1 m, the roof area that lies farther
 * than 2 m (in x, y) from every input point, buildings and valid solids, face counts.
 *
 * Header-only helper (static functions, C99 and C++). Include it AFTER polysimp.h; it uses the
 * public API only (psimp_mesh_check for the solids). Allocates with plain malloc/free, NOT
 * through the POLYSIMP_MALLOC hooks (opt->alloc_ctx goes to psimp_mesh_check only).
 *
 *   psimp_eval_options o = psimp_eval_options_default();    (zeroed fields mean the defaults)
 *   psimp_eval_report rep;
 *   if (psimp_eval_mesh(&cloud, &mesh, &o, &rep) == PSIMP_OK) ... rep.building.rms ...
 *
 * Distances are exact point-to-polygon distances: the point is projected onto the face's plane
 * (Newell normal through the vertex centroid); inside the polygon (even-odd test in the plane,
 * so non-convex faces work) the distance is the height, else the hypotenuse of the height and the
 * distance to the nearest side in the plane. A bounding-volume hierarchy over the faces' boxes
 * (median splits, nearest child first, pruned by box distance) finds the nearest face; a face of
 * many sides (a ground polygon of thousands) gets a uniform grid in its plane for the inside test
 * and the nearest side, and enters the hierarchy as blocks of that grid, so that its box does not
 * cover the scene. The roof area without points samples each roof face on one xy lattice of the
 * whole mesh, weights the samples of a face by its 3D area, and asks a 2D grid of the cloud for a
 * point within the radius (a face with no lattice node inside is tested at its vertex mean).
 * Groups: a group of kind PSIMP_SURFACE_NONE and no building (what the OBJ reader gives, since
 * OBJ keeps names only) takes its kind and building id from its name, "ground" or
 * "building_<id>_roof|wall|ground", the names psimp_lift_mesh gives.
 * Deterministic: every sum runs in point or face order; ties in the hierarchy's sort are broken by
 * piece index. Units: whatever the cloud and mesh use; the thresholds default to metres. */
#ifndef PSIMP_EVAL_H
#define PSIMP_EVAL_H
#include "polysimp.h"
#include <stdlib.h>
#include <string.h>
#include <math.h>

#if defined(__GNUC__) || defined(__clang__)
#define PSIMP_EVAL_UNUSED __attribute__((unused))
#else
#define PSIMP_EVAL_UNUSED
#endif
#ifdef __cplusplus
#define PSIMP_EVAL_CAST(T, x) (static_cast<T>(x))
#else
#define PSIMP_EVAL_CAST(T, x) ((T)(x))
#endif

typedef struct psimp_eval_options {
    uint32_t building_classes[8]; /* LAS classes of building points, bit (c & 31) of word c >> 5;
                                     all zero = {6} (ASPRS "building") */
    uint32_t ground_classes[8];   /* all zero = {2} (ASPRS "ground") */
    double within;                /* metres: the "within" fraction counts distances <= this; 0 = 0.1 */
    double uncovered_radius;      /* metres: roof farther than this in x, y from every point is
                                     uncovered; 0 = 2 */
    double lattice_step;          /* metres: xy lattice that samples the roofs; 0 = 0.25 */
    double planarity_tolerance;   /* metres, for the solid check; 0 = psimp_mesh_check's default */
    int whole_mesh_check;         /* 1: also psimp_mesh_check the whole mesh into rep->check */
    void *alloc_ctx;              /* given to psimp_mesh_check */
} psimp_eval_options;

/* Distances of one set of points to the mesh (metres). */
typedef struct psimp_eval_distances {
    size_t count;
    double rms, mean, max;
    double within_fraction;       /* fraction of the set at distance <= opt->within; 0 when empty */
} psimp_eval_distances;

typedef struct psimp_eval_report {
    int classified;               /* the cloud has LAS classes: building / ground sets are filled */
    psimp_eval_distances building, ground, all; /* all: every point, classified or not */
    double roof_area;             /* m^2, 3D area of the faces of kind PSIMP_SURFACE_ROOF */
    double roof_area_uncovered;   /* m^2 of it farther than uncovered_radius in x, y from every point */
    double roof_uncovered_fraction; /* the ratio of the two; 0 without roofs */
    size_t buildings;             /* distinct building ids among the faces' groups */
    size_t valid_solids;          /* buildings whose faces pass psimp_mesh_check with
                                     require_closed = 1: closed, 2-manifold, outwards, positive
                                     volume, planar, not degenerate, not self-intersecting */
    size_t faces, roof_faces, wall_faces, ground_faces, other_faces;
    size_t building_faces;        /* faces that belong to a building */
    double faces_per_building, roof_faces_per_building; /* 0 without buildings */
    size_t groups_from_names;     /* groups whose kind and building came from their names */
    psimp_mesh_check_report check; /* the whole mesh, require_closed = 1 (opt->whole_mesh_check) */
} psimp_eval_report;

PSIMP_EVAL_UNUSED static psimp_eval_options psimp_eval_options_default(void)
{
    psimp_eval_options o;
    memset(&o, 0, sizeof o);
    return o;
}

/* Adds LAS class cls (0..255) to a class set of psimp_eval_options. */
PSIMP_EVAL_UNUSED static void psimp_eval_class_add(uint32_t set[8], unsigned cls)
{
    if (cls < 256) set[cls >> 5] |= 1u << (cls & 31);
}

/* Kind and building id from a group name of psimp_lift_mesh: "ground" (PSIMP_SURFACE_GROUND, no
 * building) or "building_<id>_roof|wall|ground". Returns 1 when the name is one of these, else 0
 * (then *kind = PSIMP_SURFACE_NONE, *building = PSIMP_NONE). */
PSIMP_EVAL_UNUSED static int psimp_eval_group_parse(const char *name, int *kind, psimp_index *building)
{
    static const char *const kinds[4] = {"", "roof", "wall", "ground"};
    unsigned long long id = 0;
    const char *p;
    int k;
    *kind = PSIMP_SURFACE_NONE;
    *building = PSIMP_NONE;
    if (!name) return 0;
    if (!strcmp(name, "ground")) { *kind = PSIMP_SURFACE_GROUND; return 1; }
    if (strncmp(name, "building_", 9) != 0) return 0;
    p = name + 9;
    if (*p < '0' || *p > '9') return 0;
    while (*p >= '0' && *p <= '9') {
        id = id * 10 + (unsigned long long)(*p - '0');
        if (id >= (unsigned long long)PSIMP_NONE) return 0;
        ++p;
    }
    if (*p++ != '_') return 0;
    for (k = 1; k <= 3; ++k)
        if (!strcmp(p, kinds[k])) {
            *kind = k;
            *building = (psimp_index)id;
            return 1;
        }
    return 0;
}

/* ---- the face index: per-face plane frames and a bounding-volume hierarchy ---- */

typedef struct psimp_eval_face {
    double o[3], n[3], u[3], v[3]; /* origin (first vertex), unit normal, in-plane axes */
    double h0;                     /* n . (centroid - o): the plane is n . (p - o) = h0 */
    size_t first, count;           /* 2D corners in the index's uv array; count >= 1 */
    int flat;                      /* 0: no normal (degenerate); distances to its sides in 3D */
    size_t accel;                  /* its grid in the index's accel array, or (size_t)-1 */
} psimp_eval_face;

/* A uniform grid over a large face in its (u, v) frame: per cell the sides that touch it (for
 * the nearest side), per row the sides whose v-range meets the row (for the even-odd test). */
typedef struct psimp_eval_accel {
    double s0, t0, cw, ch;
    size_t gx, gy;
    size_t *cell_start, *row_start;  /* gx * gy + 1, gy + 1 */
    size_t *cell_sides, *row_sides;
} psimp_eval_accel;

typedef struct psimp_eval_node {
    double box[6];                 /* xmin ymin zmin xmax ymax zmax */
    size_t first, count;           /* leaf: pieces order[first .. first + count); inner: count = 0,
                                      children first and first + 1 */
} psimp_eval_node;

typedef struct psimp_eval_index {
    const psimp_mesh *mesh;
    size_t face_count, node_count;
    psimp_eval_face *faces;
    double *uv;                    /* 2 per corner, in each face's (u, v) frame */
    size_t piece_count;            /* what the hierarchy holds: a face, or a block of a large one */
    size_t *piece_face;
    double *centre;                /* 3 per piece: box centres, for the splits */
    size_t *order;
    psimp_eval_node *nodes;
    size_t accel_count;
    psimp_eval_accel *accel;
} psimp_eval_index;

PSIMP_EVAL_UNUSED static void psimp_eval_index_free(psimp_eval_index *ix)
{
    size_t i;
    for (i = 0; i < ix->accel_count; ++i) {
        free(ix->accel[i].cell_start); free(ix->accel[i].row_start);
        free(ix->accel[i].cell_sides); free(ix->accel[i].row_sides);
    }
    free(ix->accel);
    free(ix->faces); free(ix->uv); free(ix->piece_face); free(ix->centre); free(ix->order); free(ix->nodes);
    memset(ix, 0, sizeof(*ix));
}

/* 1 when the mesh's offsets and indices are consistent and in range. */
static int psimp_eval__mesh_ok(const psimp_mesh *m)
{
    size_t f, N;
    if (!m) return 0;
    if (m->face_count == 0) return 1;
    if (!m->face_offsets || m->face_offsets[0] != 0) return 0;
    N = m->face_offsets[m->face_count];
    if (N && (!m->face_indices || !m->positions)) return 0;
    for (f = 0; f < m->face_count; ++f)
        if (m->face_offsets[f + 1] < m->face_offsets[f] || m->face_offsets[f + 1] > N) return 0;
    for (f = 0; f < N; ++f)
        if (m->face_indices[f] >= m->vertex_count) return 0;
    if (m->face_group)
        for (f = 0; f < m->face_count; ++f)
            if (m->face_group[f] >= m->group_count || !m->groups) return 0;
    return 1;
}

static void psimp_eval__cross(const double *a, const double *b, double *c)
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* Newell normal (twice the area vector) of face f, relative to its first vertex, and the vertex
 * centroid relative to it. */
static void psimp_eval__newell(const psimp_mesh *m, size_t f, double *N, double *c)
{
    const psimp_index *ix = m->face_indices + m->face_offsets[f];
    size_t n = m->face_offsets[f + 1] - m->face_offsets[f], i;
    const double *o = m->positions + 3 * (size_t)ix[0];
    N[0] = N[1] = N[2] = c[0] = c[1] = c[2] = 0.0;
    for (i = 0; i < n; ++i) {
        const double *p = m->positions + 3 * (size_t)ix[i], *q = m->positions + 3 * (size_t)ix[(i + 1) % n];
        double px = p[0] - o[0], py = p[1] - o[1], pz = p[2] - o[2];
        double qx = q[0] - o[0], qy = q[1] - o[1], qz = q[2] - o[2];
        N[0] += (py - qy) * (pz + qz);
        N[1] += (pz - qz) * (px + qx);
        N[2] += (px - qx) * (py + qy);
        c[0] += px; c[1] += py; c[2] += pz;
    }
    if (n) { c[0] /= (double)n; c[1] /= (double)n; c[2] /= (double)n; }
}

/* 3D area of face f (half the Newell vector's norm). */
PSIMP_EVAL_UNUSED static double psimp_eval_face_area(const psimp_mesh *m, size_t f)
{
    double N[3], c[3];
    psimp_eval__newell(m, f, N, c);
    return 0.5 * sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2]);
}

static void psimp_eval__face_setup(const psimp_mesh *m, size_t f, psimp_eval_face *F, double *uv)
{
    const psimp_index *ix = m->face_indices + m->face_offsets[f];
    size_t n = m->face_offsets[f + 1] - m->face_offsets[f], i;
    double N[3], c[3], len, a[3] = {0.0, 0.0, 0.0}, ul;
    int axis;
    memcpy(F->o, m->positions + 3 * (size_t)ix[0], 3 * sizeof(double));
    F->count = n;
    psimp_eval__newell(m, f, N, c);
    len = sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2]);
    F->flat = n >= 3 && len > 0.0;
    if (!F->flat) return;
    for (i = 0; i < 3; ++i) F->n[i] = N[i] / len;
    /* u: perpendicular to n and to the axis n is least aligned with */
    axis = fabs(F->n[0]) < fabs(F->n[1]) ? (fabs(F->n[0]) < fabs(F->n[2]) ? 0 : 2) : (fabs(F->n[1]) < fabs(F->n[2]) ? 1 : 2);
    a[axis] = 1.0;
    psimp_eval__cross(F->n, a, F->u);
    ul = sqrt(F->u[0] * F->u[0] + F->u[1] * F->u[1] + F->u[2] * F->u[2]);
    for (i = 0; i < 3; ++i) F->u[i] /= ul;
    psimp_eval__cross(F->n, F->u, F->v);
    F->h0 = F->n[0] * c[0] + F->n[1] * c[1] + F->n[2] * c[2];
    for (i = 0; i < n; ++i) {
        const double *p = m->positions + 3 * (size_t)ix[i];
        double d[3];
        d[0] = p[0] - F->o[0]; d[1] = p[1] - F->o[1]; d[2] = p[2] - F->o[2];
        uv[2 * i] = F->u[0] * d[0] + F->u[1] * d[1] + F->u[2] * d[2];
        uv[2 * i + 1] = F->v[0] * d[0] + F->v[1] * d[1] + F->v[2] * d[2];
    }
}

/* Squared distance of (x, y) to the segment a-b. */
static double psimp_eval__seg_d2(double x, double y, const double *a, const double *b)
{
    double ex = b[0] - a[0], ey = b[1] - a[1], wx = x - a[0], wy = y - a[1], ee = ex * ex + ey * ey, t = 0.0;
    if (ee > 0.0) {
        t = (wx * ex + wy * ey) / ee;
        t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
    }
    wx -= t * ex; wy -= t * ey;
    return wx * wx + wy * wy;
}

/* 1 when side a-b crosses the ray from (x, y) towards +x (half-open in y, so that a vertex on
 * the ray counts once): the even-odd rule's step. Every inside test goes through it. */
static int psimp_eval__crosses(double x, double y, const double *a, const double *b)
{
    return (a[1] > y) != (b[1] > y) && x < a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
}

/* Even-odd test of (x, y) against the closed polygon xy[0 .. 2 n). */
static int psimp_eval__inside(double x, double y, const double *xy, size_t n)
{
    size_t i;
    int in = 0;
    for (i = 0; i < n; ++i)
        if (psimp_eval__crosses(x, y, xy + 2 * i, xy + 2 * ((i + 1) % n))) in = !in;
    return in;
}

/* Cells [*c0, *c1] that the range [lo, hi] meets on a grid of g cells of width w from o (clamped). */
static void psimp_eval__span(double lo, double hi, double o, double w, size_t g, size_t *c0, size_t *c1)
{
    double a = floor((lo - o) / w), b = floor((hi - o) / w), top = (double)(g - 1);
    a = a < 0.0 ? 0.0 : (a > top ? top : a);
    b = b < 0.0 ? 0.0 : (b > top ? top : b);
    *c0 = (size_t)a;
    *c1 = (size_t)b;
}

/* The cells side i (a-b) touches, conservatively: per row, the side clipped to the row padded by
 * `pad`, its s-range padded; the outer rows and columns reach to infinity. fill = 0 counts into
 * cell_start[c + 1] and row_start[r + 1]; fill = 1 writes i at cell_start[c]++, row_start[r]++. */
static void psimp_eval__cover(psimp_eval_accel *A, const double *a, const double *b, size_t i, double pad, int fill)
{
    size_t r0, r1, r, c0, c1, c;
    double dt = b[1] - a[1], ds = b[0] - a[0];
    psimp_eval__span((a[1] < b[1] ? a[1] : b[1]) - pad, (a[1] < b[1] ? b[1] : a[1]) + pad, A->t0, A->ch, A->gy, &r0, &r1);
    for (r = r0; r <= r1; ++r) {
        double ya = r == 0 ? -HUGE_VAL : A->t0 + (double)r * A->ch - pad;
        double yb = r + 1 == A->gy ? HUGE_VAL : A->t0 + (double)(r + 1) * A->ch + pad, u0 = 0.0, u1 = 1.0, sa, sb;
        if (fill) A->row_sides[A->row_start[r]++] = i;
        else A->row_start[r + 1]++;
        if (dt != 0.0) {
            double p = (ya - a[1]) / dt, q = (yb - a[1]) / dt;
            if (p > q) { double w = p; p = q; q = w; }
            if (p > u0) u0 = p;
            if (q < u1) u1 = q;
            if (u0 > u1) continue;
        }
        sa = a[0] + u0 * ds;
        sb = a[0] + u1 * ds;
        psimp_eval__span((sa < sb ? sa : sb) - pad, (sa < sb ? sb : sa) + pad, A->s0, A->cw, A->gx, &c0, &c1);
        for (c = c0; c <= c1; ++c) {
            if (fill) A->cell_sides[A->cell_start[r * A->gx + c]++] = i;
            else A->cell_start[r * A->gx + c + 1]++;
        }
    }
}

/* The grid of a face of n sides, about 4 n cells. Returns 0 when out of memory. */
static int psimp_eval__accel_build(psimp_eval_accel *A, const double *uv, size_t n)
{
    double s1 = -HUGE_VAL, t1 = -HUGE_VAL, c, pad;
    size_t i, cells, pass;
    memset(A, 0, sizeof(*A));
    A->s0 = A->t0 = HUGE_VAL;
    for (i = 0; i < n; ++i) {
        if (uv[2 * i] < A->s0) A->s0 = uv[2 * i];
        if (uv[2 * i] > s1) s1 = uv[2 * i];
        if (uv[2 * i + 1] < A->t0) A->t0 = uv[2 * i + 1];
        if (uv[2 * i + 1] > t1) t1 = uv[2 * i + 1];
    }
    c = sqrt((s1 - A->s0) * (t1 - A->t0) / (4.0 * (double)n)); /* cells of about a side's length */
    A->gx = c > 0.0 ? (size_t)ceil((s1 - A->s0) / c) : 1;
    A->gy = c > 0.0 ? (size_t)ceil((t1 - A->t0) / c) : 1;
    if (A->gx < 1) A->gx = 1;
    if (A->gy < 1) A->gy = 1;
    if (A->gx > 4 * n) A->gx = 4 * n;
    if (A->gy > 4 * n) A->gy = 4 * n;
    A->cw = (s1 - A->s0) / (double)A->gx;
    A->ch = (t1 - A->t0) / (double)A->gy;
    if (!(A->cw > 0.0)) A->cw = 1.0;
    if (!(A->ch > 0.0)) A->ch = 1.0;
    pad = 1e-9 * (A->cw * (double)A->gx + A->ch * (double)A->gy);
    cells = A->gx * A->gy;
    A->cell_start = PSIMP_EVAL_CAST(size_t *, calloc(cells + 1, sizeof(size_t)));
    A->row_start = PSIMP_EVAL_CAST(size_t *, calloc(A->gy + 1, sizeof(size_t)));
    if (!A->cell_start || !A->row_start) return 0;
    for (pass = 0; pass < 2; ++pass) {
        for (i = 0; i < n; ++i) psimp_eval__cover(A, uv + 2 * i, uv + 2 * ((i + 1) % n), i, pad, (int)pass);
        if (pass == 0) { /* counts to starts, then the arrays */
            for (i = 0; i < cells; ++i) A->cell_start[i + 1] += A->cell_start[i];
            for (i = 0; i < A->gy; ++i) A->row_start[i + 1] += A->row_start[i];
            A->cell_sides = PSIMP_EVAL_CAST(size_t *, malloc((A->cell_start[cells] + 1) * sizeof(size_t)));
            A->row_sides = PSIMP_EVAL_CAST(size_t *, malloc((A->row_start[A->gy] + 1) * sizeof(size_t)));
            if (!A->cell_sides || !A->row_sides) return 0;
        }
    }
    /* the fill moved every start to the next one's place */
    for (i = cells; i > 0; --i) A->cell_start[i] = A->cell_start[i - 1];
    A->cell_start[0] = 0;
    for (i = A->gy; i > 0; --i) A->row_start[i] = A->row_start[i - 1];
    A->row_start[0] = 0;
    return 1;
}

/* The even-odd test with the sides of one row only: the same crossings as psimp_eval__inside,
 * since a side can cross the ray at height y only when its v-range holds y. */
static int psimp_eval__accel_inside(const psimp_eval_accel *A, double x, double y, const double *uv, size_t n)
{
    size_t r, k;
    int in = 0;
    if (!(y >= A->t0) || !(y <= A->t0 + A->ch * (double)A->gy)) return 0;
    psimp_eval__span(y, y, A->t0, A->ch, A->gy, &r, &k);
    for (k = A->row_start[r]; k < A->row_start[r + 1]; ++k) {
        size_t i = A->row_sides[k];
        if (psimp_eval__crosses(x, y, uv + 2 * i, uv + 2 * ((i + 1) % n))) in = !in;
    }
    return in;
}

/* Smallest squared distance of (x, y) to the sides when below `bound`, else HUGE_VAL: cells in
 * rings around the point's cell, until the ring is farther than the best so far. */
static double psimp_eval__accel_sides(const psimp_eval_accel *A, double x, double y, const double *uv, size_t n,
                                      double bound)
{
    size_t cx, cy, dummy;
    long k, i, j, gx = (long)A->gx, gy = (long)A->gy, kmax = gx > gy ? gx : gy;
    double best = bound, cmin = A->cw < A->ch ? A->cw : A->ch;
    int found = 0;
    psimp_eval__span(x, x, A->s0, A->cw, A->gx, &cx, &dummy);
    psimp_eval__span(y, y, A->t0, A->ch, A->gy, &cy, &dummy);
    for (k = 0; k <= kmax; ++k) {
        double lb = (double)(k - 1) * cmin;
        if (k > 0 && lb * lb >= best) break;
        for (j = (long)cy - k; j <= (long)cy + k; ++j) {
            long step = (j == (long)cy - k || j == (long)cy + k) ? 1 : 2 * k;
            if (j < 0 || j >= gy) continue;
            for (i = (long)cx - k; i <= (long)cx + k; i += step ? step : 1) {
                size_t c, s;
                double ex, ey;
                if (i < 0 || i >= gx) continue;
                ex = x - (A->s0 + (double)i * A->cw); /* distance to the cell's rectangle */
                ex = ex < 0.0 ? -ex : (ex > A->cw ? ex - A->cw : 0.0);
                ey = y - (A->t0 + (double)j * A->ch);
                ey = ey < 0.0 ? -ey : (ey > A->ch ? ey - A->ch : 0.0);
                if (ex * ex + ey * ey >= best) continue;
                c = (size_t)j * A->gx + (size_t)i;
                for (s = A->cell_start[c]; s < A->cell_start[c + 1]; ++s) {
                    size_t e = A->cell_sides[s];
                    double d2 = psimp_eval__seg_d2(x, y, uv + 2 * e, uv + 2 * ((e + 1) % n));
                    if (d2 < best) { best = d2; found = 1; }
                }
            }
        }
    }
    return found ? best : HUGE_VAL;
}

/* Squared 3D distance of p to segment a-b. */
static double psimp_eval__seg3_d2(const double *p, const double *a, const double *b)
{
    double e[3], w[3], ee = 0.0, we = 0.0, t = 0.0, d2 = 0.0;
    int i;
    for (i = 0; i < 3; ++i) { e[i] = b[i] - a[i]; w[i] = p[i] - a[i]; ee += e[i] * e[i]; we += e[i] * w[i]; }
    if (ee > 0.0) t = we / ee < 0.0 ? 0.0 : (we / ee > 1.0 ? 1.0 : we / ee);
    for (i = 0; i < 3; ++i) { double d = w[i] - t * e[i]; d2 += d * d; }
    return d2;
}

/* Squared distance of p to face k of the index when below `bound`, else a value >= bound. */
static double psimp_eval__face_d2(const psimp_eval_index *ix, size_t k, const double *p, double bound)
{
    const psimp_eval_face *F = &ix->faces[k];
    const double *uv = ix->uv + 2 * F->first;
    double d[3], h, s, t, best;
    size_t i;
    if (!F->flat) {
        const psimp_mesh *m = ix->mesh;
        const psimp_index *vi = m->face_indices + m->face_offsets[k];
        best = HUGE_VAL;
        for (i = 0; i < F->count; ++i) {
            double e = psimp_eval__seg3_d2(p, m->positions + 3 * (size_t)vi[i],
                                           m->positions + 3 * (size_t)vi[(i + 1) % F->count]);
            if (e < best) best = e;
        }
        return best;
    }
    d[0] = p[0] - F->o[0]; d[1] = p[1] - F->o[1]; d[2] = p[2] - F->o[2];
    h = F->n[0] * d[0] + F->n[1] * d[1] + F->n[2] * d[2] - F->h0;
    if (h * h >= bound) return h * h; /* the plane is a lower bound */
    s = F->u[0] * d[0] + F->u[1] * d[1] + F->u[2] * d[2];
    t = F->v[0] * d[0] + F->v[1] * d[1] + F->v[2] * d[2];
    if (F->accel != (size_t)-1) {
        const psimp_eval_accel *A = &ix->accel[F->accel];
        if (psimp_eval__accel_inside(A, s, t, uv, F->count)) return h * h;
        return h * h + psimp_eval__accel_sides(A, s, t, uv, F->count, bound - h * h);
    }
    if (psimp_eval__inside(s, t, uv, F->count)) return h * h;
    best = HUGE_VAL;
    for (i = 0; i < F->count; ++i) {
        double e = psimp_eval__seg_d2(s, t, uv + 2 * i, uv + 2 * ((i + 1) % F->count));
        if (e < best) best = e;
    }
    return h * h + best;
}

/* Sort key of the hierarchy: centre along one axis, then piece index (no ties). */
typedef struct psimp_eval__key { double c; size_t f; } psimp_eval__key;
static int psimp_eval__cmp_key(const void *a, const void *b)
{
    const psimp_eval__key *x = (const psimp_eval__key *)a, *y = (const psimp_eval__key *)b;
    if (x->c != y->c) return x->c < y->c ? -1 : 1;
    return (x->f > y->f) - (x->f < y->f);
}

static void psimp_eval__box_of(const psimp_eval_index *ix, size_t first, size_t count, double *box, double *cbox,
                               const double *fbox)
{
    size_t i;
    int a;
    for (a = 0; a < 3; ++a) { box[a] = cbox[a] = HUGE_VAL; box[a + 3] = cbox[a + 3] = -HUGE_VAL; }
    for (i = first; i < first + count; ++i) {
        size_t f = ix->order[i];
        for (a = 0; a < 3; ++a) {
            double c = ix->centre[3 * f + a];
            if (fbox[6 * f + a] < box[a]) box[a] = fbox[6 * f + a];
            if (fbox[6 * f + a + 3] > box[a + 3]) box[a + 3] = fbox[6 * f + a + 3];
            if (c < cbox[a]) cbox[a] = c;
            if (c > cbox[a + 3]) cbox[a + 3] = c;
        }
    }
}

/* Faces of more sides than this get a grid: below it a plain loop over the sides is as fast. */
#define PSIMP_EVAL_BIG 24

/* Leaves hold at most this many faces: a few polygon tests cost less than more box tests. */
#define PSIMP_EVAL_LEAF 4

/* Builds the hierarchy top-down; nodes are numbered so that the children of an inner node are
 * consecutive. Returns 0 when out of memory. */
static int psimp_eval__build_tree(psimp_eval_index *ix, const double *fbox)
{
    size_t F = ix->piece_count, cap = F > 0 ? 2 * F : 1, head = 0;
    psimp_eval__key *keys = PSIMP_EVAL_CAST(psimp_eval__key *, malloc((F ? F : 1) * sizeof(psimp_eval__key)));
    double cbox[6];
    ix->nodes = PSIMP_EVAL_CAST(psimp_eval_node *, malloc(cap * sizeof(psimp_eval_node)));
    if (!keys || !ix->nodes) { free(keys); return 0; }
    ix->nodes[0].first = 0;
    ix->nodes[0].count = F;
    ix->node_count = 1;
    /* breadth-first: node `head` is split into two new nodes at the end */
    for (head = 0; head < ix->node_count; ++head) {
        psimp_eval_node *nd = &ix->nodes[head];
        size_t first = nd->first, count = nd->count, i, half;
        int axis = 0, a;
        psimp_eval__box_of(ix, first, count, nd->box, cbox, fbox);
        if (count <= PSIMP_EVAL_LEAF) continue;
        for (a = 1; a < 3; ++a)
            if (cbox[a + 3] - cbox[a] > cbox[axis + 3] - cbox[axis]) axis = a;
        for (i = 0; i < count; ++i) {
            keys[i].f = ix->order[first + i];
            keys[i].c = ix->centre[3 * keys[i].f + axis];
        }
        qsort(keys, count, sizeof(psimp_eval__key), psimp_eval__cmp_key);
        for (i = 0; i < count; ++i) ix->order[first + i] = keys[i].f;
        half = count / 2;
        nd->first = ix->node_count;
        nd->count = 0;
        ix->nodes[ix->node_count].first = first;
        ix->nodes[ix->node_count].count = half;
        ix->nodes[ix->node_count + 1].first = first + half;
        ix->nodes[ix->node_count + 1].count = count - half;
        ix->node_count += 2;
    }
    free(keys);
    return 1;
}

/* Blocks of this many cells a side (of a large face's grid) are the pieces that stand for it in
 * the hierarchy: a face that spans the scene would otherwise widen every box above it. */
#define PSIMP_EVAL_BLOCK 6

/* Appends a piece of face f with box b (6 doubles). Returns 0 when out of memory. */
static int psimp_eval__piece_add(psimp_eval_index *ix, size_t *cap, double **pbox, size_t f, const double *b)
{
    size_t k = ix->piece_count;
    int a;
    if (k == *cap) {
        size_t nc = *cap ? 2 * *cap : 64;
        size_t *pf = PSIMP_EVAL_CAST(size_t *, realloc(ix->piece_face, nc * sizeof(size_t)));
        double *pc, *pb;
        if (!pf) return 0;
        ix->piece_face = pf;
        pc = PSIMP_EVAL_CAST(double *, realloc(ix->centre, nc * 3 * sizeof(double)));
        if (!pc) return 0;
        ix->centre = pc;
        pb = PSIMP_EVAL_CAST(double *, realloc(*pbox, nc * 6 * sizeof(double)));
        if (!pb) return 0;
        *pbox = pb;
        *cap = nc;
    }
    ix->piece_face[k] = f;
    for (a = 0; a < 6; ++a) (*pbox)[6 * k + a] = b[a];
    for (a = 0; a < 3; ++a) ix->centre[3 * k + a] = 0.5 * (b[a] + b[a + 3]);
    ix->piece_count++;
    return 1;
}

/* The pieces of a large face: the blocks of its grid that some side touches or that lie inside,
 * each boxed by the 3D corners of its rectangle in the face's plane. */
static int psimp_eval__pieces_of(psimp_eval_index *ix, size_t f, size_t *cap, double **pbox)
{
    const psimp_eval_face *F = &ix->faces[f];
    const psimp_eval_accel *A = &ix->accel[F->accel];
    const double *uv = ix->uv + 2 * F->first;
    size_t I, J, i, j, B = PSIMP_EVAL_BLOCK;
    for (J = 0; J < A->gy; J += B)
        for (I = 0; I < A->gx; I += B) {
            size_t i1 = I + B < A->gx ? I + B : A->gx, j1 = J + B < A->gy ? J + B : A->gy, c;
            double s0 = A->s0 + (double)I * A->cw, s1 = A->s0 + (double)i1 * A->cw;
            double t0 = A->t0 + (double)J * A->ch, t1 = A->t0 + (double)j1 * A->ch, b[6], pad;
            int touched = 0, a;
            for (j = J; j < j1 && !touched; ++j)
                for (i = I; i < i1; ++i)
                    if (A->cell_start[j * A->gx + i + 1] > A->cell_start[j * A->gx + i]) { touched = 1; break; }
            if (!touched && !psimp_eval__accel_inside(A, 0.5 * (s0 + s1), 0.5 * (t0 + t1), uv, F->count)) continue;
            for (a = 0; a < 3; ++a) { b[a] = HUGE_VAL; b[a + 3] = -HUGE_VAL; }
            for (c = 0; c < 4; ++c) {
                double s = (c & 1) ? s1 : s0, t = (c & 2) ? t1 : t0;
                for (a = 0; a < 3; ++a) {
                    double x = F->o[a] + s * F->u[a] + t * F->v[a] + F->h0 * F->n[a];
                    if (x < b[a]) b[a] = x;
                    if (x > b[a + 3]) b[a + 3] = x;
                }
            }
            /* corners in the fitted plane, where the distances are measured; pad for rounding */
            pad = 1e-9 * (A->cw * (double)A->gx + A->ch * (double)A->gy);
            for (a = 0; a < 3; ++a) { b[a] -= pad; b[a + 3] += pad; }
            if (!psimp_eval__piece_add(ix, cap, pbox, f, b)) return 0;
        }
    return 1;
}

/* Builds the face index of `mesh` (which must outlive it). Returns PSIMP_OK,
 * PSIMP_ERR_INVALID_ARGUMENT (NULL, offsets or indices out of range) or PSIMP_ERR_OUT_OF_MEMORY;
 * *ix is zeroed on failure. */
PSIMP_EVAL_UNUSED static psimp_result psimp_eval_index_build(const psimp_mesh *mesh, psimp_eval_index *ix)
{
    size_t f, F, N, big = 0, cap = 0, k;
    double *pbox = NULL;
    if (!ix) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(ix, 0, sizeof(*ix));
    if (!psimp_eval__mesh_ok(mesh)) return PSIMP_ERR_INVALID_ARGUMENT;
    ix->mesh = mesh;
    F = ix->face_count = mesh->face_count;
    N = F ? mesh->face_offsets[F] : 0;
    ix->faces = PSIMP_EVAL_CAST(psimp_eval_face *, malloc((F ? F : 1) * sizeof(psimp_eval_face)));
    ix->uv = PSIMP_EVAL_CAST(double *, malloc((N ? N : 1) * 2 * sizeof(double)));
    if (!ix->faces || !ix->uv) goto oom;
    for (f = 0; f < F; ++f) {
        size_t s = mesh->face_offsets[f], n = mesh->face_offsets[f + 1] - s;
        ix->faces[f].first = s;
        ix->faces[f].accel = (size_t)-1;
        if (n == 0) { ix->faces[f].count = 0; ix->faces[f].flat = 0; continue; }
        psimp_eval__face_setup(mesh, f, &ix->faces[f], ix->uv + 2 * s);
        if (ix->faces[f].flat && n > PSIMP_EVAL_BIG) big++;
    }
    if (big) {
        ix->accel = PSIMP_EVAL_CAST(psimp_eval_accel *, calloc(big, sizeof(psimp_eval_accel)));
        if (!ix->accel) goto oom;
    }
    for (f = 0; f < F; ++f) {
        psimp_eval_face *fc = &ix->faces[f];
        size_t s = mesh->face_offsets[f], i;
        double b[6];
        int a;
        if (fc->count == 0) continue;
        if (fc->flat && fc->count > PSIMP_EVAL_BIG) {
            fc->accel = ix->accel_count++;
            if (!psimp_eval__accel_build(&ix->accel[fc->accel], ix->uv + 2 * s, fc->count)) goto oom;
            if (!psimp_eval__pieces_of(ix, f, &cap, &pbox)) goto oom;
            continue;
        }
        for (a = 0; a < 3; ++a) { b[a] = HUGE_VAL; b[a + 3] = -HUGE_VAL; }
        for (i = 0; i < fc->count; ++i) {
            const double *p = mesh->positions + 3 * (size_t)mesh->face_indices[s + i];
            for (a = 0; a < 3; ++a) {
                if (p[a] < b[a]) b[a] = p[a];
                if (p[a] > b[a + 3]) b[a + 3] = p[a];
            }
        }
        if (!psimp_eval__piece_add(ix, &cap, &pbox, f, b)) goto oom;
    }
    ix->order = PSIMP_EVAL_CAST(size_t *, malloc((ix->piece_count ? ix->piece_count : 1) * sizeof(size_t)));
    if (!ix->order) goto oom;
    for (k = 0; k < ix->piece_count; ++k) ix->order[k] = k;
    if (!psimp_eval__build_tree(ix, pbox)) goto oom;
    free(pbox);
    return PSIMP_OK;
oom:
    free(pbox);
    psimp_eval_index_free(ix);
    return PSIMP_ERR_OUT_OF_MEMORY;
}

static double psimp_eval__box_d2(const double *b, const double *p)
{
    double d2 = 0.0;
    int a;
    for (a = 0; a < 3; ++a) {
        double d = p[a] < b[a] ? b[a] - p[a] : (p[a] > b[a + 3] ? p[a] - b[a + 3] : 0.0);
        d2 += d * d;
    }
    return d2;
}

/* Distance (metres) of p to the nearest face; *face (may be NULL) gets its index. HUGE_VAL and
 * PSIMP_NONE for a mesh without faces. */
PSIMP_EVAL_UNUSED static double psimp_eval_index_distance(const psimp_eval_index *ix, const double *p, size_t *face)
{
    size_t stack[128], top = 0, best_f = (size_t)PSIMP_NONE, seen[8], nseen = 0;
    double best = HUGE_VAL;
    if (face) *face = (size_t)PSIMP_NONE;
    if (!ix || ix->piece_count == 0) return HUGE_VAL;
    stack[top++] = 0;
    while (top) {
        const psimp_eval_node *nd = &ix->nodes[stack[--top]];
        if (psimp_eval__box_d2(nd->box, p) >= best) continue;
        if (nd->count) {
            size_t i;
            for (i = nd->first; i < nd->first + nd->count; ++i) {
                size_t f = ix->piece_face[ix->order[i]], q;
                double d2;
                if (ix->faces[f].accel != (size_t)-1) { /* a large face: once per query suffices */
                    for (q = 0; q < nseen && q < 8; ++q)
                        if (seen[q] == f) break;
                    if (q < nseen && q < 8) continue;
                    seen[nseen++ % 8] = f;
                }
                d2 = psimp_eval__face_d2(ix, f, p, best);
                if (d2 < best) { best = d2; best_f = f; }
            }
        } else if (top + 2 <= sizeof stack / sizeof stack[0]) {
            double d0 = psimp_eval__box_d2(ix->nodes[nd->first].box, p);
            double d1 = psimp_eval__box_d2(ix->nodes[nd->first + 1].box, p);
            /* the nearer child goes on top, so it is searched first */
            if (d0 <= d1) { stack[top++] = nd->first + 1; stack[top++] = nd->first; }
            else { stack[top++] = nd->first; stack[top++] = nd->first + 1; }
        }
    }
    if (face) *face = best_f;
    return sqrt(best);
}

/* Distance of p to face f by the same formula, without an index (for checks: O(face size)). */
PSIMP_EVAL_UNUSED static double psimp_eval_face_distance(const psimp_eval_index *ix, size_t f, const double *p)
{
    if (!ix || f >= ix->face_count || ix->faces[f].count == 0) return HUGE_VAL;
    return sqrt(psimp_eval__face_d2(ix, f, p, HUGE_VAL));
}

/* ---- a 2D grid of the cloud for "is any point within r in x, y" ---- */

typedef struct psimp_eval__grid {
    double x0, y0, cell;
    size_t nx, ny;
    size_t *start;                 /* nx * ny + 1 */
    size_t *ids;
    const double *xyz;
} psimp_eval__grid;

static void psimp_eval__grid_free(psimp_eval__grid *g)
{
    free(g->start); free(g->ids);
    memset(g, 0, sizeof(*g));
}

/* Cells at least r wide (wider when the extent would need more than about 4 cells per point). */
static int psimp_eval__grid_build(psimp_eval__grid *g, const double *xyz, size_t count, double r)
{
    double xmin = HUGE_VAL, ymin = HUGE_VAL, xmax = -HUGE_VAL, ymax = -HUGE_VAL;
    size_t i, cells;
    memset(g, 0, sizeof(*g));
    g->xyz = xyz;
    for (i = 0; i < count; ++i) {
        if (xyz[3 * i] < xmin) xmin = xyz[3 * i];
        if (xyz[3 * i] > xmax) xmax = xyz[3 * i];
        if (xyz[3 * i + 1] < ymin) ymin = xyz[3 * i + 1];
        if (xyz[3 * i + 1] > ymax) ymax = xyz[3 * i + 1];
    }
    if (count == 0) { xmin = ymin = xmax = ymax = 0.0; }
    g->cell = r;
    for (;;) {
        double fx = floor((xmax - xmin) / g->cell) + 1.0, fy = floor((ymax - ymin) / g->cell) + 1.0;
        if (fx * fy <= 4.0 * (double)count + 16.0) { g->nx = (size_t)fx; g->ny = (size_t)fy; break; }
        g->cell *= 2.0;
    }
    g->x0 = xmin; g->y0 = ymin;
    cells = g->nx * g->ny;
    g->start = PSIMP_EVAL_CAST(size_t *, calloc(cells + 1, sizeof(size_t)));
    g->ids = PSIMP_EVAL_CAST(size_t *, malloc((count ? count : 1) * sizeof(size_t)));
    if (!g->start || !g->ids) { psimp_eval__grid_free(g); return 0; }
    for (i = 0; i < count; ++i) {
        size_t cx = (size_t)((xyz[3 * i] - xmin) / g->cell), cy = (size_t)((xyz[3 * i + 1] - ymin) / g->cell);
        if (cx >= g->nx) cx = g->nx - 1;
        if (cy >= g->ny) cy = g->ny - 1;
        g->start[cy * g->nx + cx + 1]++;
    }
    for (i = 0; i < cells; ++i) g->start[i + 1] += g->start[i];
    for (i = 0; i < count; ++i) { /* fill in point order, counting up from each cell's start */
        size_t cx = (size_t)((xyz[3 * i] - xmin) / g->cell), cy = (size_t)((xyz[3 * i + 1] - ymin) / g->cell);
        if (cx >= g->nx) cx = g->nx - 1;
        if (cy >= g->ny) cy = g->ny - 1;
        g->ids[g->start[cy * g->nx + cx]++] = i;
    }
    for (i = cells; i > 0; --i) g->start[i] = g->start[i - 1];
    g->start[0] = 0;
    return 1;
}

/* 1 when some point lies within r of (x, y) in the plane (r <= cell). */
static int psimp_eval__grid_near(const psimp_eval__grid *g, double x, double y, double r)
{
    double fx = floor((x - g->x0) / g->cell), fy = floor((y - g->y0) / g->cell);
    long cx0 = (long)fx - 1, cy0 = (long)fy - 1, cx, cy;
    if (!g->ids || fx < -1.0 || fy < -1.0 || fx > (double)g->nx || fy > (double)g->ny) return 0;
    for (cy = cy0 < 0 ? 0 : cy0; cy <= cy0 + 2 && cy < (long)g->ny; ++cy)
        for (cx = cx0 < 0 ? 0 : cx0; cx <= cx0 + 2 && cx < (long)g->nx; ++cx) {
            size_t c = (size_t)cy * g->nx + (size_t)cx, k;
            for (k = g->start[c]; k < g->start[c + 1]; ++k) {
                const double *p = g->xyz + 3 * g->ids[k];
                double dx = p[0] - x, dy = p[1] - y;
                if (dx * dx + dy * dy <= r * r) return 1;
            }
        }
    return 0;
}

/* ---- the whole evaluation ---- */

static void psimp_eval__finish(psimp_eval_distances *d, double sum, double sum2, size_t within)
{
    if (d->count == 0) return;
    d->mean = sum / (double)d->count;
    d->rms = sqrt(sum2 / (double)d->count);
    d->within_fraction = (double)within / (double)d->count;
}

static int psimp_eval__in_set(const uint32_t *set, unsigned c) { return (set[c >> 5] >> (c & 31)) & 1u; }

/* Effective kind and building of each group (own fields, else from the name). */
static size_t psimp_eval__groups(const psimp_mesh *m, psimp_mesh_group *out)
{
    size_t g, named = 0;
    for (g = 0; g < m->group_count; ++g) {
        out[g] = m->groups[g];
        if (out[g].kind == PSIMP_SURFACE_NONE && out[g].building == PSIMP_NONE) {
            char name[sizeof out[g].name + 1];
            memcpy(name, out[g].name, sizeof out[g].name);
            name[sizeof out[g].name] = '\0';
            if (psimp_eval_group_parse(name, &out[g].kind, &out[g].building)) named++;
        }
    }
    return named;
}

static int psimp_eval__cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Roof area and the part of it farther than r in x, y from every point of the cloud. */
static psimp_result psimp_eval__roofs(const psimp_pointcloud *cloud, const psimp_mesh *m, const int *kind,
                                      double r, double step, psimp_eval_report *rep)
{
    psimp_eval__grid g;
    double *xy = NULL, *cross = NULL;
    size_t f, maxn = 3;
    for (f = 0; f < m->face_count; ++f)
        if (m->face_offsets[f + 1] - m->face_offsets[f] > maxn) maxn = m->face_offsets[f + 1] - m->face_offsets[f];
    if (!psimp_eval__grid_build(&g, cloud->xyz, cloud->count, r)) return PSIMP_ERR_OUT_OF_MEMORY;
    xy = PSIMP_EVAL_CAST(double *, malloc(2 * maxn * sizeof(double)));
    cross = PSIMP_EVAL_CAST(double *, malloc(maxn * sizeof(double)));
    if (!xy || !cross) { free(xy); free(cross); psimp_eval__grid_free(&g); return PSIMP_ERR_OUT_OF_MEMORY; }
    for (f = 0; f < m->face_count; ++f) {
        size_t s = m->face_offsets[f], n = m->face_offsets[f + 1] - s, i, samples = 0, bare = 0;
        double area, by0 = HUGE_VAL, by1 = -HUGE_VAL, cx = 0.0, cy = 0.0;
        long j0, j1, a, b;
        if (kind[f] != PSIMP_SURFACE_ROOF || n < 3) continue;
        area = psimp_eval_face_area(m, f);
        for (i = 0; i < n; ++i) {
            const double *p = m->positions + 3 * (size_t)m->face_indices[s + i];
            xy[2 * i] = p[0]; xy[2 * i + 1] = p[1];
            cx += p[0]; cy += p[1];
            if (p[1] < by0) by0 = p[1];
            if (p[1] > by1) by1 = p[1];
        }
        /* one lattice for the whole mesh, nodes at (i + 1/2) step, so that the samples of a face
         * count in proportion to its xy area; each row by its crossings (the even-odd rule of
         * psimp_eval__inside: x is inside when an odd number of crossings lies beyond it) */
        j0 = (long)ceil(by0 / step - 0.5) - 1; j1 = (long)floor(by1 / step - 0.5) + 1;
        for (b = j0; b <= j1; ++b) {
            double y = ((double)b + 0.5) * step;
            size_t m = 0, q;
            for (i = 0; i < n; ++i) {
                const double *p0 = xy + 2 * i, *p1 = xy + 2 * ((i + 1) % n);
                if ((p0[1] > y) != (p1[1] > y)) cross[m++] = p0[0] + (y - p0[1]) * (p1[0] - p0[0]) / (p1[1] - p0[1]);
            }
            qsort(cross, m, sizeof(double), psimp_eval__cmp_double);
            for (q = 0; q + 1 < m; q += 2) { /* inside: cross[q] <= x < cross[q + 1] */
                a = (long)floor(cross[q] / step - 0.5) - 1;
                for (;; ++a) {
                    double x = ((double)a + 0.5) * step;
                    if (x < cross[q]) continue;
                    if (!(x < cross[q + 1])) break;
                    samples++;
                    if (!psimp_eval__grid_near(&g, x, y, r)) bare++;
                }
            }
        }
        rep->roof_area += area;
        if (samples) rep->roof_area_uncovered += area * (double)bare / (double)samples;
        else if (!psimp_eval__grid_near(&g, cx / (double)n, cy / (double)n, r)) rep->roof_area_uncovered += area;
    }
    if (rep->roof_area > 0.0) rep->roof_uncovered_fraction = rep->roof_area_uncovered / rep->roof_area;
    free(xy); free(cross);
    psimp_eval__grid_free(&g);
    return PSIMP_OK;
}

typedef struct psimp_eval__bf { psimp_index b; size_t f; } psimp_eval__bf;
static int psimp_eval__cmp_bf(const void *x, const void *y)
{
    const psimp_eval__bf *a = (const psimp_eval__bf *)x, *b = (const psimp_eval__bf *)y;
    if (a->b != b->b) return a->b < b->b ? -1 : 1;
    return (a->f > b->f) - (a->f < b->f);
}

/* Buildings and valid solids: each building's faces checked alone as one mesh (all positions,
 * one group), which is what psimp_mesh_check does per shell of the whole mesh. */
static psimp_result psimp_eval__solids(const psimp_mesh *m, const psimp_index *bid, const psimp_eval_options *opt,
                                       psimp_eval_report *rep)
{
    psimp_eval__bf *bf = NULL;
    psimp_index *off = NULL, *idx = NULL, *grp = NULL;
    size_t f, n = 0, i, j, N = m->face_count ? m->face_offsets[m->face_count] : 0;
    psimp_result res = PSIMP_OK;
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    co.require_closed = 1;
    co.alloc_ctx = opt->alloc_ctx;
    if (opt->planarity_tolerance > 0.0) co.planarity_tolerance = opt->planarity_tolerance;
    bf = PSIMP_EVAL_CAST(psimp_eval__bf *, malloc((m->face_count ? m->face_count : 1) * sizeof(psimp_eval__bf)));
    off = PSIMP_EVAL_CAST(psimp_index *, malloc((m->face_count + 1) * sizeof(psimp_index)));
    idx = PSIMP_EVAL_CAST(psimp_index *, malloc((N ? N : 1) * sizeof(psimp_index)));
    grp = PSIMP_EVAL_CAST(psimp_index *, calloc(m->face_count ? m->face_count : 1, sizeof(psimp_index)));
    if (!bf || !off || !idx || !grp) { res = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (f = 0; f < m->face_count; ++f)
        if (bid[f] != PSIMP_NONE) { bf[n].b = bid[f]; bf[n].f = f; n++; }
    qsort(bf, n, sizeof(psimp_eval__bf), psimp_eval__cmp_bf);
    for (i = 0; i < n; i = j) {
        psimp_mesh sub;
        psimp_mesh_group one;
        psimp_mesh_check_report cr;
        size_t k, c = 0;
        for (j = i; j < n && bf[j].b == bf[i].b; ++j) {}
        off[0] = 0;
        for (k = i; k < j; ++k) {
            size_t s = m->face_offsets[bf[k].f], e = m->face_offsets[bf[k].f + 1];
            memcpy(idx + c, m->face_indices + s, (e - s) * sizeof(psimp_index));
            c += e - s;
            off[k - i + 1] = (psimp_index)c;
        }
        memset(&one, 0, sizeof one);
        one.kind = PSIMP_SURFACE_ROOF;
        one.building = 0;
        memset(&sub, 0, sizeof sub);
        sub.vertex_count = m->vertex_count;
        sub.positions = m->positions;
        sub.face_count = j - i;
        sub.face_offsets = off;
        sub.face_indices = idx;
        sub.face_group = grp;
        sub.group_count = 1;
        sub.groups = &one;
        if ((res = psimp_mesh_check(&sub, &co, &cr)) != PSIMP_OK) goto done;
        rep->buildings++;
        if (cr.valid) rep->valid_solids++;
    }
done:
    free(bf); free(off); free(idx); free(grp);
    return res;
}

/* Evaluates `mesh` against `cloud` (both in world units, metres). opt may be NULL (defaults).
 * Returns PSIMP_OK, PSIMP_ERR_INVALID_ARGUMENT (NULL cloud, mesh or rep, a NULL array with a
 * non-zero count, mesh indices out of range) or PSIMP_ERR_OUT_OF_MEMORY; rep is zeroed first.
 * Points of a cloud without classification count in rep->all only. Against a mesh without faces
 * every distance is HUGE_VAL (and so are rms, mean and max). Faces without a group, or whose group
 * names no building, belong to no building. Cost: O(faces log faces) to index, about
 * O(log faces) per point, O(roof area / lattice_step^2) samples, and psimp_mesh_check per building. */
PSIMP_EVAL_UNUSED static psimp_result psimp_eval_mesh(const psimp_pointcloud *cloud, const psimp_mesh *mesh,
                                                      const psimp_eval_options *opt_in, psimp_eval_report *rep)
{
    psimp_eval_options opt = opt_in ? *opt_in : psimp_eval_options_default();
    psimp_eval_index ix;
    psimp_mesh_group *groups = NULL;
    psimp_index *bid = NULL;
    int *kind = NULL;
    psimp_mesh shallow;
    psimp_mesh_check_options co;
    double within, sum[3] = {0.0, 0.0, 0.0}, sum2[3] = {0.0, 0.0, 0.0};
    size_t win[3] = {0, 0, 0}, i, f;
    psimp_eval_distances *sets[3];
    psimp_result res;
    int a, empty_b = 1, empty_g = 1;
    if (!rep) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(rep, 0, sizeof(*rep));
    if (!cloud || !mesh || (cloud->count && !cloud->xyz)) return PSIMP_ERR_INVALID_ARGUMENT;
    for (a = 0; a < 8; ++a) {
        if (opt.building_classes[a]) empty_b = 0;
        if (opt.ground_classes[a]) empty_g = 0;
    }
    if (empty_b) psimp_eval_class_add(opt.building_classes, 6);
    if (empty_g) psimp_eval_class_add(opt.ground_classes, 2);
    within = opt.within > 0.0 ? opt.within : 0.1;
    if ((res = psimp_eval_index_build(mesh, &ix)) != PSIMP_OK) return res;
    /* distances, in point order */
    sets[0] = &rep->building; sets[1] = &rep->ground; sets[2] = &rep->all;
    rep->classified = cloud->classification != NULL;
    for (i = 0; i < cloud->count; ++i) {
        double d = psimp_eval_index_distance(&ix, cloud->xyz + 3 * i, NULL);
        int in[3];
        unsigned c = rep->classified ? cloud->classification[i] : 0u;
        in[0] = rep->classified && psimp_eval__in_set(opt.building_classes, c);
        in[1] = rep->classified && psimp_eval__in_set(opt.ground_classes, c);
        in[2] = 1;
        for (a = 0; a < 3; ++a) {
            if (!in[a]) continue;
            sets[a]->count++;
            sum[a] += d;
            sum2[a] += d * d;
            if (d <= within) win[a]++;
            if (d > sets[a]->max) sets[a]->max = d;
        }
    }
    for (a = 0; a < 3; ++a) psimp_eval__finish(sets[a], sum[a], sum2[a], win[a]);
    psimp_eval_index_free(&ix);
    /* kinds and buildings of the faces */
    groups = PSIMP_EVAL_CAST(psimp_mesh_group *, malloc((mesh->group_count ? mesh->group_count : 1) * sizeof(psimp_mesh_group)));
    kind = PSIMP_EVAL_CAST(int *, malloc((mesh->face_count ? mesh->face_count : 1) * sizeof(int)));
    bid = PSIMP_EVAL_CAST(psimp_index *, malloc((mesh->face_count ? mesh->face_count : 1) * sizeof(psimp_index)));
    if (!groups || !kind || !bid) { res = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    rep->groups_from_names = mesh->groups ? psimp_eval__groups(mesh, groups) : 0;
    rep->faces = mesh->face_count;
    for (f = 0; f < mesh->face_count; ++f) {
        const psimp_mesh_group *g = mesh->face_group ? &groups[mesh->face_group[f]] : NULL;
        kind[f] = g ? g->kind : PSIMP_SURFACE_NONE;
        bid[f] = g ? g->building : PSIMP_NONE;
        if (kind[f] == PSIMP_SURFACE_ROOF) rep->roof_faces++;
        else if (kind[f] == PSIMP_SURFACE_WALL) rep->wall_faces++;
        else if (kind[f] == PSIMP_SURFACE_GROUND) rep->ground_faces++;
        else rep->other_faces++;
        if (bid[f] != PSIMP_NONE) rep->building_faces++;
    }
    if ((res = psimp_eval__roofs(cloud, mesh, kind, opt.uncovered_radius > 0.0 ? opt.uncovered_radius : 2.0,
                                 opt.lattice_step > 0.0 ? opt.lattice_step : 0.25, rep)) != PSIMP_OK)
        goto done;
    if ((res = psimp_eval__solids(mesh, bid, &opt, rep)) != PSIMP_OK) goto done;
    if (rep->buildings) {
        rep->faces_per_building = (double)rep->building_faces / (double)rep->buildings;
        rep->roof_faces_per_building = (double)rep->roof_faces / (double)rep->buildings;
    }
    if (!opt.whole_mesh_check) goto done;
    /* the whole mesh once more, with the groups as evaluated */
    shallow = *mesh;
    if (mesh->groups) shallow.groups = groups;
    co = psimp_mesh_check_options_default();
    co.require_closed = 1;
    co.alloc_ctx = opt.alloc_ctx;
    if (opt.planarity_tolerance > 0.0) co.planarity_tolerance = opt.planarity_tolerance;
    res = psimp_mesh_check(&shallow, &co, &rep->check);
done:
    free(groups); free(kind); free(bid);
    if (res != PSIMP_OK) memset(rep, 0, sizeof(*rep));
    return res;
}

#endif /* PSIMP_EVAL_H */
