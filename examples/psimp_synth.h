/* examples/psimp_synth.h - seeded synthetic buildings with ground truth, for tests, demo, benches.
 *
 * Header-only helper (static functions, C99 and C++). Include it AFTER polysimp.h (it includes
 * polysimp.h itself for the declarations). Allocates with plain malloc/free, NOT through the
 * POLYSIMP_MALLOC hooks, so counting allocators in tests do not see it.
 *
 *   synth_options o = synth_options_default();   then set fields (all used as given):
 *     seed, building_count, roof_mask (SYNTH_ROOF_*), shape_mask (SYNTH_SHAPE_*), max_levels
 *     (>= 2 lets a rectangle be two blocks; L and U shapes are always 2 and 3 blocks, each block
 *     at its own height), density (roof/ground points per m^2),
 *     wall_density (points per m^2 on walls), sigma (Gaussian noise per axis, metres),
 *     outlier_fraction (extra points, fraction of the sampled count), hole_fraction (fraction of
 *     roof area dropped in discs), rotate (1: random footprint rotation), offset_x/y/z (added to
 *     every world coordinate, e.g. 548875, 4176972, 0 for UTM-like data), cell (metres of ground
 *     per building; buildings sit on a grid of cells), wall_sigma (Gaussian noise per axis on
 *     walls, metres; 0 = sigma: photogrammetry sees facades at grazing angles, so they are
 *     often several times noisier than roofs).
 *   synth_scene s; if (synth_make(&o, &s) != 0) -> out of memory (s is zeroed).
 *   psimp_pointcloud c = synth_cloud(&s);   a VIEW of s.xyz (labels = s.truth): never pass it to
 *                                            psimp_pointcloud_free; valid while s lives.
 *   s.truth[i]: global facet index (>= 0) or SYNTH_GROUND / SYNTH_WALL / SYNTH_OUTLIER.
 *   s.wall[i]: for a wall point, the index in s.edges of the edge it stands under; else -1.
 *   s.facets[f]: roof facet: building, block, plane (world, nz > 0), polygon (world xy, CCW), area.
 *   s.edges[e]: 2D ground-truth edges (world xy) with kind SYNTH_EDGE_FOOTPRINT (outline),
 *     SYNTH_EDGE_STEP (between blocks of different heights), SYNTH_EDGE_RIDGE (ridges and hips).
 *     (SYNTH_EDGE_VALLEY exists but is never produced: blocks never overlap.)
 *   s.buildings[b]: blocks (footprint rectangles, world polygon each), roof types, heights.
 *   synth_roof_facet_count(&s), synth_edges(&s, kind_mask, out, cap): convenience.
 *   synth_save_xyz(&s, path): "x y z" text file. synth_free(&s): frees all, may be called twice.
 * Ground is the plane z = offset_z (flat). Blocks of one building are stacked in height so every
 * step is at least 2.5 m high; adjacent blocks share edges exactly. */
#ifndef PSIMP_SYNTH_H
#define PSIMP_SYNTH_H
#include "polysimp.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#if defined(__GNUC__) || defined(__clang__)
#define SYNTH_UNUSED __attribute__((unused))
#else
#define SYNTH_UNUSED
#endif
#ifdef __cplusplus
#define SYNTH_CAST(T, x) (static_cast<T>(x))
#else
#define SYNTH_CAST(T, x) ((T)(x))
#endif

enum { SYNTH_ROOF_FLAT = 1, SYNTH_ROOF_GABLED = 2, SYNTH_ROOF_HIPPED = 4, SYNTH_ROOF_SHED = 8,
       SYNTH_ROOF_ALL = 15 };
enum { SYNTH_SHAPE_RECT = 1, SYNTH_SHAPE_L = 2, SYNTH_SHAPE_U = 4, SYNTH_SHAPE_ALL = 7 };
enum { SYNTH_GROUND = -2, SYNTH_WALL = -4, SYNTH_OUTLIER = -3 };
enum { SYNTH_EDGE_FOOTPRINT = 0, SYNTH_EDGE_STEP = 1, SYNTH_EDGE_RIDGE = 2, SYNTH_EDGE_VALLEY = 3 };
#define SYNTH_EDGE_MASK(kind) (1u << (kind))

typedef struct synth_options {
    unsigned long long seed;
    int building_count;
    unsigned roof_mask, shape_mask;
    int max_levels;
    double density, wall_density, sigma, outlier_fraction, hole_fraction;
    int rotate;
    double offset_x, offset_y, offset_z;
    double cell;
    double wall_sigma;
} synth_options;

typedef struct synth_facet {
    int building, block, sloped;
    psimp_plane3 plane;       /* world coordinates, nz > 0 */
    int vertex_count;
    double xy[4][2];          /* world polygon, counter-clockwise */
    double area;              /* of the xy polygon, m^2 */
} synth_facet;

typedef struct synth_edge { psimp_segment2 seg; int kind, building; } synth_edge;

typedef struct synth_block {
    double ox, oy, sx, sy;    /* rectangle in the building frame */
    int roof;                 /* SYNTH_ROOF_* (one bit) */
    double h, rise;           /* eave height above ground, roof rise (0 for flat) */
    int facet_begin, facet_count;
    double poly[4][2];        /* world footprint rectangle, counter-clockwise */
} synth_block;

typedef struct synth_building {
    int shape, block_count;
    synth_block blocks[3];
    double cx, cy, angle, wx, wy; /* world centre, rotation (radians), layout size */
    int hole_count;
    double holes[8][3];       /* building frame u, v, radius */
} synth_building;

typedef struct synth_scene {
    size_t point_count;
    double *xyz;              /* 3 * point_count, world */
    int32_t *truth;           /* point_count */
    int32_t *wall;            /* point_count: edge index of wall points, -1 for the others */
    size_t facet_count, edge_count, building_count;
    synth_facet *facets;
    synth_edge *edges;
    synth_building *buildings;
    double sigma, spacing;    /* noise and 1 / sqrt(density) */
    double offset[3];
    double bounds[4];         /* world xmin, ymin, xmax, ymax */
    int cols, rows;
    double cell;
} synth_scene;

SYNTH_UNUSED static synth_options synth_options_default(void)
{
    synth_options o;
    memset(&o, 0, sizeof o);
    o.seed = 1;
    o.building_count = 4;
    o.roof_mask = SYNTH_ROOF_ALL;
    o.shape_mask = SYNTH_SHAPE_ALL;
    o.max_levels = 2;
    o.density = 10.0;
    o.wall_density = 2.0;
    o.sigma = 0.05;
    o.outlier_fraction = 0.002;
    o.hole_fraction = 0.02;
    o.rotate = 1;
    o.cell = 45.0;
    return o;
}

/* ---- random numbers (splitmix64 seeding, xorshift64*) ---- */
typedef struct synth_rng { unsigned long long s; } synth_rng;
static double synth_uniform(synth_rng *r)
{
    r->s ^= r->s >> 12; r->s ^= r->s << 25; r->s ^= r->s >> 27;
    return (double)((r->s * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}
static double synth_range(synth_rng *r, double lo, double hi) { return lo + (hi - lo) * synth_uniform(r); }
static double synth_gauss(synth_rng *r)
{
    double u = synth_uniform(r), v = synth_uniform(r);
    if (u < 1e-300) u = 1e-300;
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}
static int synth_pick_bit(synth_rng *r, unsigned mask, unsigned all)
{
    int bits[8], n = 0, i;
    mask &= all;
    if (!mask) mask = all;
    for (i = 0; i < 8; ++i) if (mask & (1u << i)) bits[n++] = 1 << i;
    i = (int)(synth_uniform(r) * n);
    return bits[i < n ? i : n - 1];
}

/* ---- building geometry ---- */
/* Along-ridge / across coordinates (a, b) of building-frame (u, v) in block k; La, Wb sizes. */
static void synth_block_ab(const synth_block *k, double u, double v, double *a, double *b,
                           double *La, double *Wb)
{
    if (k->sx >= k->sy) { *a = u - k->ox; *b = v - k->oy; *La = k->sx; *Wb = k->sy; }
    else { *a = v - k->oy; *b = u - k->ox; *La = k->sy; *Wb = k->sx; }
}
static void synth_ab_to_uv(const synth_block *k, double a, double b, double *u, double *v)
{
    if (k->sx >= k->sy) { *u = k->ox + a; *v = k->oy + b; }
    else { *u = k->ox + b; *v = k->oy + a; }
}
/* Roof height above ground and local facet (0..3) at (a, b). */
static double synth_roof_z(const synth_block *k, double a, double b, double La, double Wb, int *facet)
{
    double m, t;
    *facet = 0;
    switch (k->roof) {
    case SYNTH_ROOF_SHED: return k->h + k->rise * b / Wb;
    case SYNTH_ROOF_GABLED:
        if (b >= 0.5 * Wb) *facet = 1;
        return k->h + k->rise * (1.0 - fabs(b - 0.5 * Wb) / (0.5 * Wb));
    case SYNTH_ROOF_HIPPED:
        m = b; *facet = 0;
        t = Wb - b; if (t < m) { m = t; *facet = 1; }
        t = a; if (t < m) { m = t; *facet = 2; }
        t = La - a; if (t < m) { m = t; *facet = 3; }
        return k->h + k->rise * m / (0.5 * Wb);
    default: return k->h;
    }
}
static void synth_to_world(const synth_building *B, const synth_scene *s, double u, double v,
                           double *x, double *y)
{
    double c = cos(B->angle), sn = sin(B->angle), du = u - 0.5 * B->wx, dv = v - 0.5 * B->wy;
    *x = B->cx + c * du - sn * dv + s->offset[0];
    *y = B->cy + sn * du + c * dv + s->offset[1];
}
static void synth_to_frame(const synth_building *B, const synth_scene *s, double x, double y,
                           double *u, double *v)
{
    double c = cos(B->angle), sn = sin(B->angle), dx = x - s->offset[0] - B->cx, dy = y - s->offset[1] - B->cy;
    *u = c * dx + sn * dy + 0.5 * B->wx;
    *v = -sn * dx + c * dy + 0.5 * B->wy;
}
/* Scene height above ground at world (x, y); block index (or -1) and global facet. */
static double synth_height(const synth_scene *s, double x, double y, int *building, int *block, int *facet)
{
    int col = (int)floor((x - s->offset[0]) / s->cell), row = (int)floor((y - s->offset[1]) / s->cell), k;
    double u, v, a, b, La, Wb, z;
    const synth_building *B;
    *building = -1; *block = -1; *facet = -1;
    if (col < 0 || row < 0 || col >= s->cols || row >= s->rows) return 0.0;
    if ((size_t)(row * s->cols + col) >= s->building_count) return 0.0;
    B = &s->buildings[row * s->cols + col];
    synth_to_frame(B, s, x, y, &u, &v);
    for (k = 0; k < B->block_count; ++k) {
        const synth_block *K = &B->blocks[k];
        int f;
        if (u < K->ox || v < K->oy || u >= K->ox + K->sx || v >= K->oy + K->sy) continue;
        synth_block_ab(K, u, v, &a, &b, &La, &Wb);
        z = synth_roof_z(K, a, b, La, Wb, &f);
        *building = row * s->cols + col; *block = k; *facet = K->facet_begin + f;
        return z;
    }
    return 0.0;
}

static int synth_push_edge(synth_scene *s, size_t *cap, const synth_building *B, double u0, double v0,
                           double u1, double v1, int kind, int building)
{
    synth_edge *e;
    if ((u1 - u0) * (u1 - u0) + (v1 - v0) * (v1 - v0) < 1e-12) return 0;
    if (s->edge_count == *cap) {
        size_t nc = *cap ? *cap * 2 : 64;
        synth_edge *p = SYNTH_CAST(synth_edge *, realloc(s->edges, nc * sizeof *p));
        if (!p) return -1;
        s->edges = p; *cap = nc;
    }
    e = &s->edges[s->edge_count++];
    synth_to_world(B, s, u0, v0, &e->seg.x0, &e->seg.y0);
    synth_to_world(B, s, u1, v1, &e->seg.x1, &e->seg.y1);
    e->kind = kind; e->building = building;
    return 0;
}

/* Block layout of one building (building-frame rectangles). */
static void synth_layout(synth_rng *r, synth_building *B, int shape, int levels)
{
    double a = synth_range(r, 12.0, 22.0), b = synth_range(r, 8.0, 14.0);
    synth_block *K = B->blocks;
    memset(B->blocks, 0, sizeof B->blocks);
    if (shape == SYNTH_SHAPE_RECT && levels >= 2) { /* two blocks side by side */
        double c = synth_range(r, 0.4, 0.6) * a;
        K[0].ox = 0; K[0].oy = 0; K[0].sx = c; K[0].sy = b;
        K[1].ox = c; K[1].oy = 0; K[1].sx = a - c; K[1].sy = b;
        B->block_count = 2; B->wx = a; B->wy = b;
    } else if (shape == SYNTH_SHAPE_RECT) {
        K[0].sx = a; K[0].sy = b; B->block_count = 1; B->wx = a; B->wy = b;
    } else if (shape == SYNTH_SHAPE_L) {
        double c = synth_range(r, 6.0, a - 4.0), d = synth_range(r, 6.0, 10.0);
        K[0].sx = a; K[0].sy = b;
        K[1].ox = 0; K[1].oy = b; K[1].sx = c; K[1].sy = d;
        B->block_count = 2; B->wx = a; B->wy = b + d;
    } else {
        double c, d;
        a = synth_range(r, 18.0, 24.0);
        c = synth_range(r, 6.0, 0.5 * a - 3.0); d = synth_range(r, 6.0, 10.0);
        K[0].sx = a; K[0].sy = b;
        K[1].ox = 0; K[1].oy = b; K[1].sx = c; K[1].sy = d;
        K[2].ox = a - c; K[2].oy = b; K[2].sx = c; K[2].sy = d;
        B->block_count = 3; B->wx = a; B->wy = b + d;
    }
}

/* Roof type and heights of each block: stacked so that every step is >= 2.5 m. */
static void synth_roofs(synth_rng *r, synth_building *B, unsigned roof_mask)
{
    int k;
    double base = synth_range(r, 3.0, 8.0);
    for (k = 0; k < B->block_count; ++k) {
        synth_block *K = &B->blocks[k];
        double La = K->sx >= K->sy ? K->sx : K->sy, Wb = K->sx >= K->sy ? K->sy : K->sx, pitch;
        int tries = 0;
        K->roof = synth_pick_bit(r, roof_mask, SYNTH_ROOF_ALL);
        while (K->roof == SYNTH_ROOF_HIPPED && La - Wb < 3.0 && tries++ < 8)
            K->roof = synth_pick_bit(r, roof_mask, SYNTH_ROOF_ALL);
        if (K->roof == SYNTH_ROOF_HIPPED && La - Wb < 3.0) K->roof = SYNTH_ROOF_GABLED;
        if (K->roof == SYNTH_ROOF_GABLED && !(roof_mask & SYNTH_ROOF_GABLED) && (roof_mask & SYNTH_ROOF_FLAT))
            K->roof = SYNTH_ROOF_FLAT;
        pitch = synth_range(r, 20.0, 40.0) * 3.141592653589793 / 180.0;
        K->h = base;
        if (K->roof == SYNTH_ROOF_FLAT) K->rise = 0.0;
        else if (K->roof == SYNTH_ROOF_SHED) K->rise = Wb * tan(0.5 * pitch);
        else K->rise = 0.5 * Wb * tan(pitch);
        base = K->h + K->rise + synth_range(r, 2.5, 5.0); /* adjacent blocks always differ */
    }
}

/* Facet polygons in (a, b) coordinates for block K; returns the count. */
static int synth_facet_polys(const synth_block *K, double P[4][4][2], int nv[4])
{
    double La = K->sx >= K->sy ? K->sx : K->sy, Wb = K->sx >= K->sy ? K->sy : K->sx, h = 0.5 * Wb;
    int i;
    for (i = 0; i < 4; ++i) nv[i] = 0;
#define SYNTH_V(f, a_, b_) do { P[f][nv[f]][0] = (a_); P[f][nv[f]][1] = (b_); nv[f]++; } while (0)
    switch (K->roof) {
    case SYNTH_ROOF_GABLED:
        SYNTH_V(0, 0, 0); SYNTH_V(0, La, 0); SYNTH_V(0, La, h); SYNTH_V(0, 0, h);
        SYNTH_V(1, 0, h); SYNTH_V(1, La, h); SYNTH_V(1, La, Wb); SYNTH_V(1, 0, Wb);
        return 2;
    case SYNTH_ROOF_HIPPED:
        SYNTH_V(0, 0, 0); SYNTH_V(0, La, 0); SYNTH_V(0, La - h, h); SYNTH_V(0, h, h);
        SYNTH_V(1, h, h); SYNTH_V(1, La - h, h); SYNTH_V(1, La, Wb); SYNTH_V(1, 0, Wb);
        SYNTH_V(2, 0, 0); SYNTH_V(2, h, h); SYNTH_V(2, 0, Wb);
        SYNTH_V(3, La, 0); SYNTH_V(3, La, Wb); SYNTH_V(3, La - h, h);
        return 4;
    default:
        SYNTH_V(0, 0, 0); SYNTH_V(0, La, 0); SYNTH_V(0, La, Wb); SYNTH_V(0, 0, Wb);
        return 1;
    }
#undef SYNTH_V
}

static double synth_poly_area(const double (*xy)[2], int n)
{
    double a = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        int j = (i + 1) % n;
        a += xy[i][0] * xy[j][1] - xy[j][0] * xy[i][1];
    }
    return 0.5 * a;
}
static void synth_poly_ccw(double (*xy)[2], int n)
{
    int i;
    if (synth_poly_area((const double (*)[2])xy, n) >= 0.0) return;
    for (i = 0; i < n / 2; ++i) {
        double t0 = xy[i][0], t1 = xy[i][1];
        xy[i][0] = xy[n - 1 - i][0]; xy[i][1] = xy[n - 1 - i][1];
        xy[n - 1 - i][0] = t0; xy[n - 1 - i][1] = t1;
    }
}

/* Facets (with world planes) of every block of building bi. */
static int synth_add_facets(synth_scene *s, size_t *cap, int bi)
{
    synth_building *B = &s->buildings[bi];
    int k, f, i;
    for (k = 0; k < B->block_count; ++k) {
        synth_block *K = &B->blocks[k];
        double P[4][4][2], La = K->sx >= K->sy ? K->sx : K->sy, Wb = K->sx >= K->sy ? K->sy : K->sx;
        int nv[4], nf = synth_facet_polys(K, P, nv);
        K->facet_begin = (int)s->facet_count; K->facet_count = nf;
        for (f = 0; f < nf; ++f) {
            synth_facet *F;
            double p[3][3], e1[3], e2[3], n[3], len, ca = 0, cb = 0;
            if (s->facet_count == *cap) {
                size_t nc = *cap ? *cap * 2 : 64;
                synth_facet *q = SYNTH_CAST(synth_facet *, realloc(s->facets, nc * sizeof *q));
                if (!q) return -1;
                s->facets = q; *cap = nc;
            }
            F = &s->facets[s->facet_count++];
            memset(F, 0, sizeof *F);
            F->building = bi; F->block = k; F->sloped = K->roof != SYNTH_ROOF_FLAT;
            F->vertex_count = nv[f];
            for (i = 0; i < nv[f]; ++i) { ca += P[f][i][0] / nv[f]; cb += P[f][i][1] / nv[f]; }
            for (i = 0; i < nv[f]; ++i) {
                double u, v;
                synth_ab_to_uv(K, P[f][i][0], P[f][i][1], &u, &v);
                synth_to_world(B, s, u, v, &F->xy[i][0], &F->xy[i][1]);
            }
            synth_poly_ccw(F->xy, nv[f]);
            F->area = synth_poly_area((const double (*)[2])F->xy, nv[f]);
            /* plane from three points nudged toward the facet centre (inside the facet) */
            for (i = 0; i < 3; ++i) {
                double a = 0.5 * (P[f][i][0] + ca), b = 0.5 * (P[f][i][1] + cb), u, v, z;
                int ff;
                z = synth_roof_z(K, a, b, La, Wb, &ff);
                (void)ff;
                synth_ab_to_uv(K, a, b, &u, &v);
                synth_to_world(B, s, u, v, &p[i][0], &p[i][1]);
                p[i][2] = z + s->offset[2];
            }
            for (i = 0; i < 3; ++i) { e1[i] = p[1][i] - p[0][i]; e2[i] = p[2][i] - p[0][i]; }
            n[0] = e1[1] * e2[2] - e1[2] * e2[1];
            n[1] = e1[2] * e2[0] - e1[0] * e2[2];
            n[2] = e1[0] * e2[1] - e1[1] * e2[0];
            len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            if (n[2] < 0) len = -len;
            F->plane.nx = n[0] / len; F->plane.ny = n[1] / len; F->plane.nz = n[2] / len;
            F->plane.d = -(F->plane.nx * p[0][0] + F->plane.ny * p[0][1] + F->plane.nz * p[0][2]);
        }
        for (i = 0; i < 4; ++i) {
            static const double cu[4] = {0, 1, 1, 0}, cv[4] = {0, 0, 1, 1};
            synth_to_world(B, s, K->ox + cu[i] * K->sx, K->oy + cv[i] * K->sy, &K->poly[i][0], &K->poly[i][1]);
        }
    }
    return 0;
}

/* Outline (footprint) and step edges: each block side minus the parts shared with other blocks;
 * shared parts are steps (recorded once, from the lower-index block). Then ridges and hips. */
static int synth_add_edges(synth_scene *s, size_t *cap, int bi)
{
    const synth_building *B = &s->buildings[bi];
    int k, side, j;
    for (k = 0; k < B->block_count; ++k) {
        const synth_block *K = &B->blocks[k];
        for (side = 0; side < 4; ++side) {
            /* side 0: v = oy, 1: u = ox + sx, 2: v = oy + sy, 3: u = ox; interval along the side */
            int horiz = side % 2 == 0;
            double c = side == 0 ? K->oy : side == 1 ? K->ox + K->sx : side == 2 ? K->oy + K->sy : K->ox;
            double lo = horiz ? K->ox : K->oy, hi = horiz ? K->ox + K->sx : K->oy + K->sy;
            double iv[8][2];
            int n = 1, m, t;
            iv[0][0] = lo; iv[0][1] = hi;
            for (j = 0; j < B->block_count; ++j) {
                const synth_block *J = &B->blocks[j];
                double oc, olo, ohi;
                if (j == k) continue;
                /* J's opposite side on the same line */
                oc = side == 0 ? J->oy + J->sy : side == 1 ? J->ox : side == 2 ? J->oy : J->ox + J->sx;
                if (fabs(oc - c) > 1e-9) continue;
                olo = horiz ? J->ox : J->oy; ohi = horiz ? J->ox + J->sx : J->oy + J->sy;
                if (k < j) {
                    double a0 = olo > lo ? olo : lo, a1 = ohi < hi ? ohi : hi;
                    if (a1 > a0 && (horiz ? synth_push_edge(s, cap, B, a0, c, a1, c, SYNTH_EDGE_STEP, bi)
                                          : synth_push_edge(s, cap, B, c, a0, c, a1, SYNTH_EDGE_STEP, bi))) return -1;
                }
                for (m = 0, t = n; m < t; ++m) { /* subtract [olo, ohi] */
                    double x0 = iv[m][0], x1 = iv[m][1];
                    if (ohi <= x0 || olo >= x1) continue;
                    iv[m][0] = x0; iv[m][1] = olo > x0 ? olo : x0;
                    if (ohi < x1 && n < 8) { iv[n][0] = ohi; iv[n][1] = x1; n++; }
                }
            }
            for (m = 0; m < n; ++m) {
                if (iv[m][1] - iv[m][0] < 1e-9) continue;
                if (horiz ? synth_push_edge(s, cap, B, iv[m][0], c, iv[m][1], c, SYNTH_EDGE_FOOTPRINT, bi)
                          : synth_push_edge(s, cap, B, c, iv[m][0], c, iv[m][1], SYNTH_EDGE_FOOTPRINT, bi)) return -1;
            }
        }
        {   /* ridges and hips in (a, b), mapped to (u, v) */
            double La = K->sx >= K->sy ? K->sx : K->sy, Wb = K->sx >= K->sy ? K->sy : K->sx, h = 0.5 * Wb;
            double E[5][4];
            int ne = 0, e;
            if (K->roof == SYNTH_ROOF_GABLED) { E[0][0] = 0; E[0][1] = h; E[0][2] = La; E[0][3] = h; ne = 1; }
            if (K->roof == SYNTH_ROOF_HIPPED) {
                double T[5][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}};
                T[0][0] = h; T[0][1] = h; T[0][2] = La - h; T[0][3] = h;
                T[1][0] = 0; T[1][1] = 0; T[1][2] = h; T[1][3] = h;
                T[2][0] = 0; T[2][1] = Wb; T[2][2] = h; T[2][3] = h;
                T[3][0] = La; T[3][1] = 0; T[3][2] = La - h; T[3][3] = h;
                T[4][0] = La; T[4][1] = Wb; T[4][2] = La - h; T[4][3] = h;
                memcpy(E, T, sizeof T); ne = 5;
            }
            for (e = 0; e < ne; ++e) {
                double u0, v0, u1, v1;
                synth_ab_to_uv(K, E[e][0], E[e][1], &u0, &v0);
                synth_ab_to_uv(K, E[e][2], E[e][3], &u1, &v1);
                if (synth_push_edge(s, cap, B, u0, v0, u1, v1, SYNTH_EDGE_RIDGE, bi)) return -1;
            }
        }
    }
    return 0;
}

/* ---- sampling ---- */
typedef struct synth_pts { size_t n, cap; double *xyz; int32_t *truth, *wall; } synth_pts;
static int synth_push_point_s(synth_scene *s, synth_pts *P, synth_rng *r, double x, double y, double z,
                              int32_t truth, double sigma, int32_t wall)
{
    if (P->n == P->cap) {
        size_t nc = P->cap ? P->cap * 2 : 4096;
        double *q = SYNTH_CAST(double *, realloc(P->xyz, nc * 3 * sizeof(double)));
        int32_t *t;
        if (!q) return -1;
        P->xyz = q;
        t = SYNTH_CAST(int32_t *, realloc(P->truth, nc * sizeof(int32_t)));
        if (!t) return -1;
        P->truth = t;
        t = SYNTH_CAST(int32_t *, realloc(P->wall, nc * sizeof(int32_t)));
        if (!t) return -1;
        P->wall = t; P->cap = nc;
    }
    (void)s;
    P->xyz[3 * P->n + 0] = x + sigma * synth_gauss(r);
    P->xyz[3 * P->n + 1] = y + sigma * synth_gauss(r);
    P->xyz[3 * P->n + 2] = z + sigma * synth_gauss(r);
    P->wall[P->n] = wall;
    P->truth[P->n++] = truth;
    return 0;
}
static int synth_push_point(synth_scene *s, synth_pts *P, synth_rng *r, double x, double y, double z,
                            int32_t truth)
{
    return synth_push_point_s(s, P, r, x, y, z, truth, s->sigma, -1);
}

static int synth_in_hole(const synth_building *B, const synth_scene *s, double x, double y)
{
    double u, v;
    int h;
    if (!B->hole_count) return 0;
    synth_to_frame(B, s, x, y, &u, &v);
    for (h = 0; h < B->hole_count; ++h) {
        double du = u - B->holes[h][0], dv = v - B->holes[h][1];
        if (du * du + dv * dv < B->holes[h][2] * B->holes[h][2]) return 1;
    }
    return 0;
}

/* Airborne-like stratified sampling of roofs and ground (one point per jittered grid cell). */
static int synth_sample_top(synth_scene *s, synth_pts *P, synth_rng *r, double density)
{
    double sp = 1.0 / sqrt(density), W = s->cols * s->cell, H = s->rows * s->cell;
    size_t nx = (size_t)ceil(W / sp), ny = (size_t)ceil(H / sp), i, j;
    for (j = 0; j < ny; ++j)
        for (i = 0; i < nx; ++i) {
            double x = s->offset[0] + ((double)i + synth_uniform(r)) * sp;
            double y = s->offset[1] + ((double)j + synth_uniform(r)) * sp;
            int b, k, f;
            double z = synth_height(s, x, y, &b, &k, &f);
            if (b >= 0 && synth_in_hole(&s->buildings[b], s, x, y)) continue;
            if (synth_push_point(s, P, r, x, y, z + s->offset[2], b >= 0 ? f : SYNTH_GROUND)) return -1;
        }
    return 0;
}

/* Sparse wall points under every outline and step edge, between the heights on both sides. */
static int synth_sample_walls(synth_scene *s, synth_pts *P, synth_rng *r, double wd, double wsigma)
{
    size_t e;
    double sp;
    if (wd <= 0) return 0;
    sp = 1.0 / sqrt(wd);
    for (e = 0; e < s->edge_count; ++e) {
        const synth_edge *E = &s->edges[e];
        double dx = E->seg.x1 - E->seg.x0, dy = E->seg.y1 - E->seg.y0, len = sqrt(dx * dx + dy * dy);
        double nx = -dy / len, ny = dx / len;
        size_t nt, it;
        if (E->kind != SYNTH_EDGE_FOOTPRINT && E->kind != SYNTH_EDGE_STEP) continue;
        nt = (size_t)ceil(len / sp);
        for (it = 0; it < nt; ++it) {
            double t = ((double)it + synth_uniform(r)) / (double)nt, x = E->seg.x0 + t * dx, y = E->seg.y0 + t * dy;
            int b, k, f;
            double z1 = synth_height(s, x + 0.01 * nx, y + 0.01 * ny, &b, &k, &f);
            double z2 = synth_height(s, x - 0.01 * nx, y - 0.01 * ny, &b, &k, &f);
            double lo = z1 < z2 ? z1 : z2, hi = z1 < z2 ? z2 : z1;
            size_t nz = (size_t)floor((hi - lo) / sp), iz;
            for (iz = 0; iz < nz; ++iz) {
                double z = lo + ((double)iz + synth_uniform(r)) * (hi - lo) / (double)nz;
                if (synth_push_point_s(s, P, r, x, y, z + s->offset[2], SYNTH_WALL, wsigma, (int32_t)e)) return -1;
            }
        }
    }
    return 0;
}

static int synth_sample_outliers(synth_scene *s, synth_pts *P, synth_rng *r, double fraction)
{
    size_t n = (size_t)(fraction * (double)P->n), i;
    for (i = 0; i < n; ++i) {
        double x = s->offset[0] + synth_uniform(r) * s->cols * s->cell;
        double y = s->offset[1] + synth_uniform(r) * s->rows * s->cell;
        double z = s->offset[2] + synth_range(r, -3.0, 30.0);
        if (synth_push_point(s, P, r, x, y, z, SYNTH_OUTLIER)) return -1;
    }
    return 0;
}

SYNTH_UNUSED static void synth_free(synth_scene *s)
{
    if (!s) return;
    free(s->xyz); free(s->truth); free(s->wall); free(s->facets); free(s->edges); free(s->buildings);
    memset(s, 0, sizeof *s);
}

static void synth_make_building(synth_scene *s, synth_rng *r, const synth_options *o, int bi)
{
    synth_building *B = &s->buildings[bi];
    int levels = o->max_levels < 1 ? 1 : o->max_levels > 3 ? 3 : o->max_levels, h;
    int shape = synth_pick_bit(r, o->shape_mask, SYNTH_SHAPE_ALL);
    double area = 0.0;
    memset(B, 0, sizeof *B);
    B->shape = shape;
    levels = 1 + (int)(synth_uniform(r) * levels);
    synth_layout(r, B, shape, levels);
    synth_roofs(r, B, o->roof_mask);
    B->angle = o->rotate ? synth_range(r, 0.0, 3.141592653589793) : 0.0;
    B->cx = ((bi % s->cols) + 0.5) * s->cell;
    B->cy = ((bi / s->cols) + 0.5) * s->cell;
    for (h = 0; h < B->block_count; ++h) area += B->blocks[h].sx * B->blocks[h].sy;
    if (o->hole_fraction > 0) {
        double want = o->hole_fraction * area, got = 0.0;
        while (got < want && B->hole_count < 8) {
            const synth_block *K = &B->blocks[(int)(synth_uniform(r) * B->block_count) % B->block_count];
            double rad = synth_range(r, 0.7, 1.5);
            B->holes[B->hole_count][0] = K->ox + synth_range(r, 0.2, 0.8) * K->sx;
            B->holes[B->hole_count][1] = K->oy + synth_range(r, 0.2, 0.8) * K->sy;
            B->holes[B->hole_count][2] = rad;
            B->hole_count++;
            got += 3.141592653589793 * rad * rad;
        }
    }
}

/* Builds the scene; returns 0, or -1 when out of memory (then *s is zeroed). */
SYNTH_UNUSED static int synth_make(const synth_options *o, synth_scene *s)
{
    synth_rng r;
    synth_pts P;
    size_t fcap = 0, ecap = 0;
    int nb = o->building_count < 1 ? 1 : o->building_count, bi;
    memset(s, 0, sizeof *s);
    memset(&P, 0, sizeof P);
    r.s = o->seed * 0x9E3779B97F4A7C15ULL + 0x2545F4914F6CDD1DULL;
    if (!r.s) r.s = 1;
    s->cell = o->cell > 30.0 ? o->cell : 45.0;
    s->sigma = o->sigma > 0 ? o->sigma : 0.0;
    s->offset[0] = o->offset_x; s->offset[1] = o->offset_y; s->offset[2] = o->offset_z;
    s->cols = (int)ceil(sqrt((double)nb));
    s->rows = (nb + s->cols - 1) / s->cols;
    s->spacing = 1.0 / sqrt(o->density > 0 ? o->density : 10.0);
    s->bounds[0] = s->offset[0]; s->bounds[1] = s->offset[1];
    s->bounds[2] = s->offset[0] + s->cols * s->cell; s->bounds[3] = s->offset[1] + s->rows * s->cell;
    s->buildings = SYNTH_CAST(synth_building *, calloc((size_t)nb, sizeof(synth_building)));
    if (!s->buildings) goto fail;
    s->building_count = (size_t)nb;
    for (bi = 0; bi < nb; ++bi) synth_make_building(s, &r, o, bi);
    for (bi = 0; bi < nb; ++bi)
        if (synth_add_facets(s, &fcap, bi) || synth_add_edges(s, &ecap, bi)) goto fail;
    if (synth_sample_top(s, &P, &r, o->density > 0 ? o->density : 10.0)) goto fail;
    if (synth_sample_walls(s, &P, &r, o->wall_density, o->wall_sigma > 0 ? o->wall_sigma : s->sigma)) goto fail;
    if (synth_sample_outliers(s, &P, &r, o->outlier_fraction)) goto fail;
    s->xyz = P.xyz; s->truth = P.truth; s->wall = P.wall; s->point_count = P.n;
    return 0;
fail:
    free(P.xyz); free(P.truth); free(P.wall);
    synth_free(s);
    return -1;
}

/* A view of the scene's points as a psimp_pointcloud (labels = ground truth). Do not free it. */
SYNTH_UNUSED static psimp_pointcloud synth_cloud(const synth_scene *s)
{
    psimp_pointcloud c;
    memset(&c, 0, sizeof c);
    c.count = s->point_count;
    c.xyz = s->xyz;
    c.labels = s->truth;
    return c;
}

SYNTH_UNUSED static size_t synth_roof_facet_count(const synth_scene *s) { return s->facet_count; }

/* Copies up to `cap` edges whose kind is in kind_mask (SYNTH_EDGE_MASK bits) to out (may be NULL);
 * returns how many match. */
SYNTH_UNUSED static size_t synth_edges(const synth_scene *s, unsigned kind_mask, psimp_segment2 *out, size_t cap)
{
    size_t i, n = 0;
    for (i = 0; i < s->edge_count; ++i) {
        if (!(kind_mask & SYNTH_EDGE_MASK(s->edges[i].kind))) continue;
        if (out && n < cap) out[n] = s->edges[i].seg;
        n++;
    }
    return n;
}

/* Writes "x y z" lines; returns 0 or -1. */
SYNTH_UNUSED static int synth_save_xyz(const synth_scene *s, const char *path)
{
    FILE *f = fopen(path, "w");
    size_t i;
    if (!f) return -1;
    for (i = 0; i < s->point_count; ++i)
        fprintf(f, "%.4f %.4f %.4f\n", s->xyz[3 * i], s->xyz[3 * i + 1], s->xyz[3 * i + 2]);
    return fclose(f) == 0 ? 0 : -1;
}
#endif /* PSIMP_SYNTH_H */
