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
 * step is at least 2.5 m high; adjacent blocks share edges exactly.
 *
 * Realistic airborne scenes (synth_city_*; separate from the above, which stays bit-identical):
 *   synth_city s; synth_city_make_scene(SYNTH_SCENE_*, seed, density, &s) -> 0, or -1 (bad kind,
 *     out of memory; s zeroed). density: pulses per m^2, 0 = 12 (AHN3-like); 1 is Autzen-sparse.
 *     SYNTH_SCENE_TERRAIN   100 x 100 m, 12% slope, 3 m of relief, nothing else
 *     SYNTH_SCENE_TREE      40 x 40 m, one tree on a 6% slope
 *     SYNTH_SCENE_TREES     70 x 70 m, six trees on an 8% slope with 1.5 m of relief
 *     SYNTH_SCENE_HOUSE_TREE 45 x 45 m, one house (1 or 2 units) and a tree overhanging it
 *     SYNTH_SCENE_ROW_SLOPE 80 x 80 m, a row of 6 attached houses climbing a 10% slope
 *     SYNTH_SCENE_TOWN      200 x 160 m: about 26 buildings (22 houses, 4 rows of 3 to 8 units),
 *                           60 trees (10 over houses), 16 hedges, 24 cars, a canal, 16 gaps
 *     SYNTH_SCENE_TOWER     50 x 50 m, one house and a square tower under a conical spire
 *     SYNTH_SCENE_TOWER_CONE 50 x 50 m, the same with the cone over the tower's whole top (no flat
 *                           top or gallery left: the conical roofs of round towers)
 *   Or synth_city_options o = synth_city_options_default() (or synth_city_scene_options(kind,
 *   seed, &o)), set fields (used as given, a few clamped), synth_city_make(&o, &s):
 *     seed, size_x/size_y (m), density (pulses/m^2), wall_ratio (facade points per m^2 as a
 *     fraction of density: airborne scans see few walls), sigma (noise per axis, m),
 *     outlier_fraction (class 7 points above and below), beam_radius (a pulse across a roof
 *     edge also returns from below, within this distance of the edge), class_error (fraction misclassified as
 *     a neighbouring class), error_patches (fraction of those errors in patches 1-3 m across),
 *     slope (terrain gradient, <= 0.15, random direction), undulation (peak-to-peak m of relief,
 *     waves of 60-200 m), houses, rows, row_units (0: 3-8), towers, trees, trees_touching, hedges, cars,
 *     canal (0/1), occlusions (gaps of missing points beside tall objects), roof_mask, align
 *     (1: buildings face the slope), offset_x/y/z.
 *   Buildings: units side by side (s.units), each on the terrain at its centre (walls reach down
 *     to the terrain), roof flat/gabled/hipped/shed; neighbouring roofs in disjoint height ranges.
 *     s.buildings[b].planar_regions = roof_planes (its facets in s.facets) + wall_planes (four
 *     outline sides + one step per shared wall): the true planar region count.
 *   Trees: crowns (ellipsoid or cone, 3-20 m high, radius 2-6 m) sampled through the volume;
 *     a pulse gives 1-4 returns, the last often on the ground; touching trees overhang a roof.
 *   Per point: xyz (world), cls (LAS class with errors), true_cls, returns (return number low 4
 *     bits, number of returns high 4), surface (roof facet >= 0, SYNTH_GROUND, SYNTH_WALL,
 *     SYNTH_SPIRE, SYNTH_TREE, SYNTH_HEDGE, SYNTH_CAR, SYNTH_OUTLIER), object (building/tree/hedge/car index,
 *     -1), pulse. Classes: 2 ground, 6 roofs and walls, 3/4/5 vegetation below 0.5 m / 2 m /
 *     above (height above terrain), 1 cars, 7 outliers; water (9) has no points (crowns on the
 *     bank may overhang it). No normals.
 *   synth_city_cloud(&s): a view (classification = cls, labels = surface, normals NULL); set
 *     c.classification = NULL for a run without classes. synth_city_terrain_z(&s, x, y),
 *     synth_city_planar_regions(&s), synth_city_save_las(&s, path, scale, use_true) (LAS 1.2
 *     point format 1 with classes and returns), synth_city_save_truth(&s, path) (text),
 *     synth_city_crop(&s, axis, at) (the points below a cut, as a tile's edge cuts buildings),
 *     synth_city_free(&s). examples/make_scene.c writes them: --scene NAME, .las or .ply. */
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

/* ======== realistic airborne scenes: synth_city_* ========
 * Terrain relief, attached row houses, trees with multiple returns, hedges, cars, a canal without
 * points, occlusion gaps, LAS classes with errors, sampled like an airborne survey (vertical
 * pulses on a jittered grid, sparse wall points, no normals). Coordinates of everything stored
 * (points, facets, buildings, trees, boxes) are world coordinates (offset included).
 * The synth_make scenes above are separate and unchanged. */
enum { SYNTH_TREE = -5, SYNTH_HEDGE = -6, SYNTH_CAR = -7, SYNTH_SPIRE = -8 }; /* spire: a cone, no facet */
enum { SYNTH_LAS_OTHER = 1, SYNTH_LAS_GROUND = 2, SYNTH_LAS_LOW_VEG = 3, SYNTH_LAS_MEDIUM_VEG = 4,
       SYNTH_LAS_HIGH_VEG = 5, SYNTH_LAS_BUILDING = 6, SYNTH_LAS_NOISE = 7, SYNTH_LAS_WATER = 9 };
enum { SYNTH_SCENE_TERRAIN = 0, SYNTH_SCENE_TREE = 1, SYNTH_SCENE_TREES = 2, SYNTH_SCENE_HOUSE_TREE = 3,
       SYNTH_SCENE_ROW_SLOPE = 4, SYNTH_SCENE_TOWN = 5, SYNTH_SCENE_TOWER = 6,
       SYNTH_SCENE_TOWER_CONE = 7, SYNTH_SCENE_COUNT = 8 };
#define SYNTH_CITY_MAX_RETURNS 4

typedef struct synth_city_options {
    unsigned long long seed;
    double size_x, size_y;        /* extent of the scene, metres */
    double density;               /* pulses per m^2 (AHN3-like 12; sparse 1) */
    double wall_ratio;            /* wall points per m^2 of facade, as a fraction of density */
    double sigma;                 /* Gaussian noise per axis, metres */
    double outlier_fraction;      /* extra noise points (class 7), fraction of the sampled count */
    double class_error;           /* fraction of points given a neighbouring wrong class */
    double error_patches;         /* fraction of those errors in patches 1 to 3 m across (the
                                     rest independent per point): classifiers err by regions */
    double beam_radius;           /* laser footprint radius, m: a pulse across a roof edge gives
                                     a second return below it (ground or lower roof) */
    double slope;                 /* terrain gradient (rise over run), clamped to 0..0.15 */
    double undulation;            /* peak-to-peak height of the low-frequency relief, metres */
    int houses;                   /* detached houses (1 or 2 units) */
    int rows, row_units;          /* rows of attached houses; units per row (0: 3 to 8 at random) */
    int towers;                   /* square towers 6-8 m wide, flat tops 10-16 m high, each under a
                                     conical spire 8-14 m high that no plane fits (church towers) */
    int spire_covers;             /* 1: the spire's foot covers the tower's whole top, corners and
                                     all (a conical roof, as on round towers: no flat top to find) */
    int trees, trees_touching;    /* trees; how many of them overhang a building */
    int hedges, cars;
    int canal;                    /* 1: a canal (water, no points) across the scene */
    int occlusions;               /* gaps of missing points next to tall objects */
    unsigned roof_mask;           /* SYNTH_ROOF_* */
    int align;                    /* 1: buildings face the slope direction (rows climb the slope) */
    double offset_x, offset_y, offset_z;
} synth_city_options;

typedef struct synth_unit {       /* one house of a row: a rectangle of the building frame */
    int building, roof, ridge_u;  /* ridge_u: the ridge (or shed slope axis) runs along u */
    double ox, oy, sx, sy;
    double base, h, rise;         /* base: world z of the terrain at its centre; eave h above it */
    double spire, spire_r;        /* a cone over the unit's middle: height above the roof, base radius */
    int facet_begin, facet_count;
} synth_unit;

typedef struct synth_city_building {
    int unit_begin, unit_count, row; /* units side by side along u, all of depth wy */
    double cx, cy, angle, wx, wy;    /* world centre, rotation (radians), frame size */
    double poly[4][2];               /* world footprint, counter-clockwise */
    double bbox[4];                  /* world xmin, ymin, xmax, ymax */
    int facet_begin, facet_count;
    int roof_planes, wall_planes, planar_regions; /* true planar regions = roof + wall planes */
} synth_city_building;

typedef struct synth_tree {
    double x, y, z0;                 /* trunk (world), terrain z there */
    double base, top, radius;        /* crown base and top above z0, crown radius */
    int cone, touches;               /* conifer crown; building the crown overhangs, or -1 */
} synth_tree;

typedef struct synth_box { double cx, cy, angle, lx, ly, h, z0; } synth_box; /* hedge, car, canal */

typedef struct synth_city {
    size_t point_count;
    double *xyz;                     /* 3 * point_count, world */
    uint8_t *cls;                    /* LAS class as a classifier would give it (with errors) */
    uint8_t *true_cls;               /* true LAS class */
    uint8_t *returns;                /* return number (low 4 bits), number of returns (high 4) */
    int32_t *surface;                /* roof facet (>= 0) or SYNTH_GROUND/WALL/TREE/HEDGE/CAR/OUTLIER */
    int32_t *object;                 /* building, tree, hedge or car index; -1 for ground, outliers */
    uint32_t *pulse;                 /* pulse of the point (returns of one pulse share it) */
    size_t pulse_count;
    size_t building_count, unit_count, facet_count, tree_count, hedge_count, car_count, occlusion_count;
    synth_city_building *buildings;
    synth_unit *units;
    synth_facet *facets;             /* roof planes; facet.block = unit index within its building */
    synth_tree *trees;
    synth_box *hedges, *cars;
    double (*occlusions)[3];         /* world x, y, radius */
    int canal;
    synth_box water;                 /* the canal when canal != 0 (h unused) */
    double slope, slope_dir, undulation;
    double wave[3][4];               /* relief: kx, ky, phase, amplitude */
    double sigma, spacing, class_error, error_patches, beam_radius;
    double offset[3], bounds[4], size[2];
} synth_city;

SYNTH_UNUSED static synth_city_options synth_city_options_default(void)
{
    synth_city_options o;
    memset(&o, 0, sizeof o);
    o.seed = 1;
    o.size_x = 100.0; o.size_y = 100.0;
    o.density = 12.0;
    o.wall_ratio = 0.04;
    o.sigma = 0.05;
    o.outlier_fraction = 0.0005;
    o.class_error = 0.03;
    o.error_patches = 0.5;
    o.beam_radius = 0.2;
    o.slope = 0.05;
    o.undulation = 1.5;
    o.houses = 6; o.rows = 1; o.row_units = 0;
    o.trees = 12; o.trees_touching = 2;
    o.hedges = 4; o.cars = 6; o.canal = 0; o.occlusions = 4;
    o.roof_mask = SYNTH_ROOF_ALL;
    return o;
}

/* Options of the special scenes (SYNTH_SCENE_*); returns 0, or -1 for an unknown kind. */
SYNTH_UNUSED static int synth_city_scene_options(int kind, unsigned long long seed, synth_city_options *o)
{
    *o = synth_city_options_default();
    o->seed = seed;
    o->houses = 0; o->rows = 0; o->trees = 0; o->trees_touching = 0; o->hedges = 0; o->cars = 0;
    o->occlusions = 0;
    switch (kind) {
    case SYNTH_SCENE_TERRAIN: o->slope = 0.12; o->undulation = 3.0; return 0;
    case SYNTH_SCENE_TREE: o->size_x = o->size_y = 40.0; o->trees = 1; o->slope = 0.06; o->undulation = 0.5; return 0;
    case SYNTH_SCENE_TREES: o->size_x = o->size_y = 70.0; o->trees = 6; o->slope = 0.08; o->undulation = 1.5; return 0;
    case SYNTH_SCENE_HOUSE_TREE:
        o->size_x = o->size_y = 45.0; o->houses = 1; o->trees = 1; o->trees_touching = 1; o->slope = 0.03;
        o->undulation = 0.5; return 0;
    case SYNTH_SCENE_ROW_SLOPE:
        o->size_x = o->size_y = 80.0; o->rows = 1; o->row_units = 6; o->slope = 0.10; o->undulation = 0.0;
        o->align = 1; return 0;
    case SYNTH_SCENE_TOWN:
        o->size_x = 200.0; o->size_y = 160.0; o->houses = 22; o->rows = 4; o->trees = 60;
        o->trees_touching = 10; o->hedges = 16; o->cars = 24; o->canal = 1; o->occlusions = 16;
        o->slope = 0.03; o->undulation = 1.5; return 0;
    case SYNTH_SCENE_TOWER:
        o->size_x = o->size_y = 50.0; o->houses = 1; o->towers = 1; o->slope = 0.03; o->undulation = 0.5; return 0;
    case SYNTH_SCENE_TOWER_CONE:
        o->size_x = o->size_y = 50.0; o->houses = 1; o->towers = 1; o->spire_covers = 1; o->slope = 0.03;
        o->undulation = 0.5; return 0;
    default: return -1;
    }
}

/* ---- terrain ---- */
/* Terrain z (world) at world (x, y): a plane of gradient `slope` plus the low-frequency waves. */
SYNTH_UNUSED static double synth_city_terrain_z(const synth_city *s, double x, double y)
{
    double lx = x - s->offset[0] - 0.5 * s->size[0], ly = y - s->offset[1] - 0.5 * s->size[1];
    double z = s->offset[2] + s->slope * (cos(s->slope_dir) * lx + sin(s->slope_dir) * ly);
    int k;
    for (k = 0; k < 3; ++k) z += s->wave[k][3] * sin(s->wave[k][0] * lx + s->wave[k][1] * ly + s->wave[k][2]);
    return z;
}

/* ---- placement: oriented rectangles that must not overlap ---- */
typedef struct synth_obb { double cx, cy, c, s, hx, hy; int kind; } synth_obb;
enum { SYNTH_OBB_WATER = 1, SYNTH_OBB_BUILDING = 2, SYNTH_OBB_TRUNK = 4, SYNTH_OBB_HEDGE = 8, SYNTH_OBB_CAR = 16 };
static synth_obb synth_obb_make(double cx, double cy, double angle, double hx, double hy, int kind)
{
    synth_obb b;
    b.cx = cx; b.cy = cy; b.c = cos(angle); b.s = sin(angle); b.hx = hx; b.hy = hy; b.kind = kind;
    return b;
}
static int synth_obb_overlap(const synth_obb *A, const synth_obb *B, double margin)
{
    double ax[4][2];
    int k;
    ax[0][0] = A->c; ax[0][1] = A->s; ax[1][0] = -A->s; ax[1][1] = A->c;
    ax[2][0] = B->c; ax[2][1] = B->s; ax[3][0] = -B->s; ax[3][1] = B->c;
    for (k = 0; k < 4; ++k) { /* separating axis test */
        double d = fabs((B->cx - A->cx) * ax[k][0] + (B->cy - A->cy) * ax[k][1]);
        double ra = A->hx * fabs(A->c * ax[k][0] + A->s * ax[k][1]) + A->hy * fabs(-A->s * ax[k][0] + A->c * ax[k][1]);
        double rb = B->hx * fabs(B->c * ax[k][0] + B->s * ax[k][1]) + B->hy * fabs(-B->s * ax[k][0] + B->c * ax[k][1]);
        if (d > ra + rb + margin) return 0;
    }
    return 1;
}
/* 1 when b overlaps none of the n obstacles of a kind in mask (except index skip). */
static int synth_obb_free(const synth_obb *list, size_t n, const synth_obb *b, int mask, double margin, long skip)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if ((long)i != skip && (list[i].kind & mask) && synth_obb_overlap(&list[i], b, margin)) return 0;
    return 1;
}
/* 1 when the rectangle (local centre, half sizes, angle) lies inside the scene with a border. */
static int synth_obb_inside(const synth_city *s, const synth_obb *b, double border)
{
    double ex = b->hx * fabs(b->c) + b->hy * fabs(b->s), ey = b->hx * fabs(b->s) + b->hy * fabs(b->c);
    return b->cx - ex >= border && b->cy - ey >= border && b->cx + ex <= s->size[0] - border &&
           b->cy + ey <= s->size[1] - border;
}

/* ---- buildings ---- */
static void synth_city_to_frame(const synth_city_building *B, double x, double y, double *u, double *v)
{
    double c = cos(B->angle), sn = sin(B->angle), dx = x - B->cx, dy = y - B->cy;
    *u = c * dx + sn * dy + 0.5 * B->wx;
    *v = -sn * dx + c * dy + 0.5 * B->wy;
}
static void synth_city_to_world(const synth_city_building *B, double u, double v, double *x, double *y)
{
    double c = cos(B->angle), sn = sin(B->angle), du = u - 0.5 * B->wx, dv = v - 0.5 * B->wy;
    *x = B->cx + c * du - sn * dv;
    *y = B->cy + sn * du + c * dv;
}
static void synth_unit_ab(const synth_unit *U, double u, double v, double *a, double *b, double *La, double *Wb)
{
    if (U->ridge_u) { *a = u - U->ox; *b = v - U->oy; *La = U->sx; *Wb = U->sy; }
    else { *a = v - U->oy; *b = u - U->ox; *La = U->sy; *Wb = U->sx; }
}
static void synth_unit_uv(const synth_unit *U, double a, double b, double *u, double *v)
{
    if (U->ridge_u) { *u = U->ox + a; *v = U->oy + b; }
    else { *u = U->ox + b; *v = U->oy + a; }
}
/* Roof z (world) of unit U at frame (u, v); local facet index in *facet. */
static double synth_unit_roof(const synth_unit *U, double u, double v, int *facet)
{
    synth_block K;
    double a, b, La, Wb;
    memset(&K, 0, sizeof K);
    K.roof = U->roof; K.h = U->h; K.rise = U->rise;
    synth_unit_ab(U, u, v, &a, &b, &La, &Wb);
    return U->base + synth_roof_z(&K, a, b, La, Wb, facet);
}
/* Facet polygons of a roof in (a, b) for any La, Wb (the ridge need not be the long side). */
static int synth_unit_polys(int roof, double La, double Wb, double P[4][4][2], int nv[4])
{
    double h = 0.5 * Wb;
    int i;
    for (i = 0; i < 4; ++i) nv[i] = 0;
#define SYNTH_V(f, a_, b_) do { P[f][nv[f]][0] = (a_); P[f][nv[f]][1] = (b_); nv[f]++; } while (0)
    switch (roof) {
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

/* Roof type, eave height and rise of a unit; hipped roofs need a ridge 3 m longer than the width. */
static void synth_unit_roof_type(synth_rng *r, synth_unit *U, unsigned mask, double hlo, double hhi)
{
    double La = U->ridge_u ? U->sx : U->sy, Wb = U->ridge_u ? U->sy : U->sx;
    double pitch = synth_range(r, 25.0, 45.0) * 3.141592653589793 / 180.0;
    U->roof = synth_pick_bit(r, mask, SYNTH_ROOF_ALL);
    if (U->roof == SYNTH_ROOF_HIPPED && La - Wb < 3.0) U->roof = SYNTH_ROOF_GABLED;
    U->h = synth_range(r, hlo, hhi);
    if (U->roof == SYNTH_ROOF_FLAT) U->rise = 0.0;
    else if (U->roof == SYNTH_ROOF_SHED) U->rise = Wb * tan(0.5 * pitch);
    else U->rise = 0.5 * Wb * tan(pitch);
}

/* Makes the neighbouring units' roofs lie in disjoint height ranges at least 1 m apart, so that
 * every shared wall shows one step and no two roofs of a building are coplanar. */
static void synth_unit_stack(synth_rng *r, const synth_unit *P, synth_unit *U)
{
    const double step = 1.0;
    double eP = P->base + P->h, tP = eP + P->rise, eU = U->base + U->h, tU = eU + U->rise;
    double lower;
    if (tP + step <= eU || tU + step <= eP) return;
    lower = eP - step - U->rise - U->base;
    if (lower >= 3.0 && synth_uniform(r) < 0.5) U->h = lower;
    else U->h = tP + step - U->base;
}

static int synth_city_add_facets(synth_city *s, size_t *cap, int bi)
{
    synth_city_building *B = &s->buildings[bi];
    int k;
    B->facet_begin = (int)s->facet_count;
    for (k = 0; k < B->unit_count; ++k) {
        synth_unit *U = &s->units[B->unit_begin + k];
        double La = U->ridge_u ? U->sx : U->sy, Wb = U->ridge_u ? U->sy : U->sx, P[4][4][2];
        int nv[4], nf = synth_unit_polys(U->roof, La, Wb, P, nv), f, i;
        U->facet_begin = (int)s->facet_count; U->facet_count = nf;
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
            F->building = bi; F->block = k; F->sloped = U->roof != SYNTH_ROOF_FLAT;
            F->vertex_count = nv[f];
            for (i = 0; i < nv[f]; ++i) {
                double u, v;
                ca += P[f][i][0] / nv[f]; cb += P[f][i][1] / nv[f];
                synth_unit_uv(U, P[f][i][0], P[f][i][1], &u, &v);
                synth_city_to_world(B, u, v, &F->xy[i][0], &F->xy[i][1]);
            }
            synth_poly_ccw(F->xy, nv[f]);
            F->area = synth_poly_area((const double (*)[2])F->xy, nv[f]);
            for (i = 0; i < 3; ++i) { /* three points nudged toward the facet centre */
                double u, v;
                int ff;
                synth_unit_uv(U, 0.5 * (P[f][i][0] + ca), 0.5 * (P[f][i][1] + cb), &u, &v);
                p[i][2] = synth_unit_roof(U, u, v, &ff);
                synth_city_to_world(B, u, v, &p[i][0], &p[i][1]);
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
    }
    B->facet_count = (int)s->facet_count - B->facet_begin;
    B->roof_planes = B->facet_count;
    B->wall_planes = 4 + B->unit_count - 1; /* the four sides of the outline, one step per shared wall */
    B->planar_regions = B->roof_planes + B->wall_planes;
    return 0;
}

/* Unit of building B at world (x, y), or NULL. */
static const synth_unit *synth_city_unit_at(const synth_city *s, const synth_city_building *B, double x, double y,
                                            double *u, double *v)
{
    int k;
    if (x < B->bbox[0] || y < B->bbox[1] || x > B->bbox[2] || y > B->bbox[3]) return NULL;
    synth_city_to_frame(B, x, y, u, v);
    if (*v < 0 || *v >= B->wy || *u < 0 || *u >= B->wx) return NULL;
    for (k = 0; k < B->unit_count; ++k) {
        const synth_unit *U = &s->units[B->unit_begin + k];
        if (*u >= U->ox && *u < U->ox + U->sx) return U;
    }
    return NULL;
}

/* 1 when world (x, y) is inside box b (its rectangle); frame coordinates in *a, *b. */
static int synth_box_at(const synth_box *bx, double x, double y, double *a, double *b)
{
    double c = cos(bx->angle), sn = sin(bx->angle), dx = x - bx->cx, dy = y - bx->cy;
    *a = c * dx + sn * dy; *b = -sn * dx + c * dy;
    return fabs(*a) <= 0.5 * bx->lx && fabs(*b) <= 0.5 * bx->ly;
}
static int synth_city_in_water(const synth_city *s, double x, double y)
{
    double a, b;
    return s->canal && synth_box_at(&s->water, x, y, &a, &b);
}
static int synth_city_occluded(const synth_city *s, double x, double y)
{
    size_t i;
    for (i = 0; i < s->occlusion_count; ++i) {
        double dx = x - s->occlusions[i][0], dy = y - s->occlusions[i][1];
        if (dx * dx + dy * dy < s->occlusions[i][2] * s->occlusions[i][2]) return 1;
    }
    return 0;
}

/* Highest hard surface at world (x, y): z, truth surface / object, LAS class; 0 over water. */
static int synth_city_surface(const synth_city *s, double x, double y, double *z, int32_t *surface,
                              int32_t *object, int *cls)
{
    size_t i;
    double a, b;
    *z = synth_city_terrain_z(s, x, y); *surface = SYNTH_GROUND; *object = -1; *cls = SYNTH_LAS_GROUND;
    if (synth_city_in_water(s, x, y)) return 0;
    for (i = 0; i < s->building_count; ++i) {
        double u, v;
        int f;
        const synth_unit *U = synth_city_unit_at(s, &s->buildings[i], x, y, &u, &v);
        if (!U) continue;
        *z = synth_unit_roof(U, u, v, &f);
        *surface = U->facet_begin + f; *object = (int32_t)i; *cls = SYNTH_LAS_BUILDING;
        if (U->spire > 0) {
            double d = hypot(u - U->ox - 0.5 * U->sx, v - U->oy - 0.5 * U->sy);
            if (d < U->spire_r) { *z += U->spire * (1.0 - d / U->spire_r); *surface = SYNTH_SPIRE; }
        }
        return 1;
    }
    for (i = 0; i < s->car_count; ++i) { /* body 0.9 m high, cabin 1.5 m over its middle */
        const synth_box *C = &s->cars[i];
        if (!synth_box_at(C, x, y, &a, &b)) continue;
        *z = C->z0 + (a > -1.0 && a < 1.3 ? C->h : 0.6 * C->h);
        *surface = SYNTH_CAR; *object = (int32_t)i; *cls = SYNTH_LAS_OTHER;
        return 1;
    }
    return 1;
}

/* ---- point arrays ---- */
typedef struct synth_cpts {
    size_t n, cap;
    double *xyz;
    uint8_t *cls, *ret;
    int32_t *surface, *object;
    uint32_t *pulse;
} synth_cpts;
static int synth_cpts_push(synth_cpts *P, synth_rng *r, double sigma, double x, double y, double z, int cls,
                           int32_t surface, int32_t object, int ret, int nret, uint32_t pulse)
{
    if (P->n == P->cap) {
        size_t nc = P->cap ? P->cap * 2 : 8192;
        double *q = SYNTH_CAST(double *, realloc(P->xyz, nc * 3 * sizeof(double)));
        uint8_t *c;
        int32_t *t;
        uint32_t *pu;
        if (!q) return -1;
        P->xyz = q;
        if (!(c = SYNTH_CAST(uint8_t *, realloc(P->cls, nc)))) return -1;
        P->cls = c;
        if (!(c = SYNTH_CAST(uint8_t *, realloc(P->ret, nc)))) return -1;
        P->ret = c;
        if (!(t = SYNTH_CAST(int32_t *, realloc(P->surface, nc * sizeof(int32_t))))) return -1;
        P->surface = t;
        if (!(t = SYNTH_CAST(int32_t *, realloc(P->object, nc * sizeof(int32_t))))) return -1;
        P->object = t;
        if (!(pu = SYNTH_CAST(uint32_t *, realloc(P->pulse, nc * sizeof(uint32_t))))) return -1;
        P->pulse = pu;
        P->cap = nc;
    }
    P->xyz[3 * P->n + 0] = x + sigma * synth_gauss(r);
    P->xyz[3 * P->n + 1] = y + sigma * synth_gauss(r);
    P->xyz[3 * P->n + 2] = z + sigma * synth_gauss(r);
    P->cls[P->n] = (uint8_t)cls;
    P->ret[P->n] = (uint8_t)(ret | (nret << 4));
    P->surface[P->n] = surface; P->object[P->n] = object; P->pulse[P->n] = pulse;
    P->n++;
    return 0;
}
static void synth_cpts_free(synth_cpts *P)
{
    free(P->xyz); free(P->cls); free(P->ret); free(P->surface); free(P->object); free(P->pulse);
    memset(P, 0, sizeof *P);
}

/* LAS vegetation class of a point hag metres above the terrain. */
static int synth_veg_class(double hag)
{
    return hag < 0.5 ? SYNTH_LAS_LOW_VEG : hag < 2.0 ? SYNTH_LAS_MEDIUM_VEG : SYNTH_LAS_HIGH_VEG;
}

/* Vertical extent [lo, hi] (world z) of tree T's crown at world (x, y); 0 when outside. */
static int synth_tree_span(const synth_tree *T, double x, double y, double *lo, double *hi)
{
    double dx = x - T->x, dy = y - T->y, d2 = (dx * dx + dy * dy) / (T->radius * T->radius);
    if (d2 >= 1.0) return 0;
    if (T->cone) {
        *lo = T->z0 + T->base;
        *hi = T->z0 + T->top - (T->top - T->base) * sqrt(d2);
    } else {
        double c = 0.5 * (T->base + T->top), hh = 0.5 * (T->top - T->base), w = hh * sqrt(1.0 - d2);
        *lo = T->z0 + c - w; *hi = T->z0 + c + w;
    }
    return 1;
}

/* One pulse at world (x, y): returns through the crowns and hedges from the top, then the hard
 * surface unless the foliage stopped the pulse, up to SYNTH_CITY_MAX_RETURNS. */
static int synth_city_pulse(synth_city *s, synth_cpts *P, synth_rng *r, double x, double y, uint32_t pulse)
{
    typedef struct { double lo, hi, lambda; int32_t surface, object; } span;
    typedef struct { double z; int32_t surface, object; int cls; } ret;
    span sp[8];
    ret rt[SYNTH_CITY_MAX_RETURNS];
    int ns = 0, nr = 0, i, j, cls, hard;
    double zs, zt = synth_city_terrain_z(s, x, y), zcur = HUGE_VAL, a, b;
    int32_t surf, obj;
    size_t t;
    hard = synth_city_surface(s, x, y, &zs, &surf, &obj, &cls);
    for (t = 0; t < s->tree_count && ns < 8; ++t) {
        double lo, hi;
        if (!synth_tree_span(&s->trees[t], x, y, &lo, &hi)) continue;
        if (lo < zs + 0.3) lo = zs + 0.3; /* foliage stands clear of roofs and ground */
        if (hi <= lo) continue;
        sp[ns].lo = lo; sp[ns].hi = hi; sp[ns].lambda = 0.25 * (hi - lo) + 0.4;
        sp[ns].surface = SYNTH_TREE; sp[ns].object = (int32_t)t; ns++;
    }
    for (t = 0; t < s->hedge_count && ns < 8; ++t) {
        const synth_box *H = &s->hedges[t];
        if (!synth_box_at(H, x, y, &a, &b)) continue;
        sp[ns].lo = zt + 0.05;
        sp[ns].hi = zt + H->h * (0.9 + 0.1 * sin(3.1 * a) * cos(2.3 * b + 1.0)); /* rough top */
        sp[ns].lambda = 0.3; sp[ns].surface = SYNTH_HEDGE; sp[ns].object = (int32_t)t; ns++;
    }
    for (i = 1; i < ns; ++i) /* highest first */
        for (j = i; j > 0 && sp[j].hi > sp[j - 1].hi; --j) { span q = sp[j]; sp[j] = sp[j - 1]; sp[j - 1] = q; }
    for (i = 0; i < ns && nr < SYNTH_CITY_MAX_RETURNS; ++i) {
        double z = sp[i].hi < zcur ? sp[i].hi : zcur;
        while (nr < SYNTH_CITY_MAX_RETURNS) {
            z -= -sp[i].lambda * log(1.0 - synth_uniform(r));
            if (z < sp[i].lo) break;
            rt[nr].z = z; rt[nr].surface = sp[i].surface; rt[nr].object = sp[i].object;
            rt[nr].cls = synth_veg_class(z - zt); nr++;
            z -= 1.2; /* the receiver cannot separate returns closer than this */
        }
        zcur = z;
    }
    if (hard && nr < SYNTH_CITY_MAX_RETURNS && (nr == 0 || synth_uniform(r) < 0.55) && !synth_city_occluded(s, x, y)) {
        rt[nr].z = zs; rt[nr].surface = surf; rt[nr].object = obj; rt[nr].cls = cls; nr++;
        if (surf >= 0 && s->beam_radius > 0 && nr < SYNTH_CITY_MAX_RETURNS) {
            /* the part of the beam past the nearest edge of the unit returns from below */
            const synth_city_building *B = &s->buildings[obj];
            double u, v, d, du = 0, dv = 0, x2, y2, z2;
            const synth_unit *U = synth_city_unit_at(s, B, x, y, &u, &v);
            int32_t surf2, obj2;
            int cls2;
            if (U) {
                d = u - U->ox; du = -1;
                if (U->ox + U->sx - u < d) { d = U->ox + U->sx - u; du = 1; }
                if (v < d) { d = v; du = 0; dv = -1; }
                if (B->wy - v < d) { d = B->wy - v; du = 0; dv = 1; }
                if (d < s->beam_radius && synth_uniform(r) < 0.5 * (1.0 - d / s->beam_radius)) {
                    synth_city_to_world(B, u + du * (d + 0.01), v + dv * (d + 0.01), &x2, &y2);
                    if (synth_city_surface(s, x2, y2, &z2, &surf2, &obj2, &cls2) && z2 < zs - 1.2) {
                        rt[nr].z = z2; rt[nr].surface = surf2; rt[nr].object = obj2; rt[nr].cls = cls2; nr++;
                    }
                }
            }
        }
    }
    for (i = 0; i < nr; ++i)
        if (synth_cpts_push(P, r, s->sigma, x, y, rt[i].z, rt[i].cls, rt[i].surface, rt[i].object, i + 1, nr, pulse))
            return -1;
    return 0;
}

/* Wall points of building bi: its four outline sides from the terrain up to the roof edge, and
 * the steps between neighbouring units. Facades behind a crown are mostly hidden. */
static int synth_city_walls(synth_city *s, synth_cpts *P, synth_rng *r, int bi, double wd)
{
    const synth_city_building *B = &s->buildings[bi];
    double sp = 1.0 / sqrt(wd);
    int side;
    for (side = 0; side < 4 + B->unit_count - 1; ++side) {
        /* sides 0..3: v = 0, u = wx, v = wy, u = 0; side 4 + j: the wall where unit j + 1 starts */
        double u0, v0, u1, v1, len, nu, nv;
        size_t nt, it;
        if (side == 0) { u0 = 0; v0 = 0; u1 = B->wx; v1 = 0; nu = 0; nv = 1; }
        else if (side == 1) { u0 = B->wx; v0 = 0; u1 = B->wx; v1 = B->wy; nu = -1; nv = 0; }
        else if (side == 2) { u0 = B->wx; v0 = B->wy; u1 = 0; v1 = B->wy; nu = 0; nv = -1; }
        else if (side == 3) { u0 = 0; v0 = B->wy; u1 = 0; v1 = 0; nu = 1; nv = 0; }
        else { u0 = u1 = s->units[B->unit_begin + side - 3].ox; v0 = 0; v1 = B->wy; nu = 1; nv = 0; }
        len = sqrt((u1 - u0) * (u1 - u0) + (v1 - v0) * (v1 - v0));
        nt = (size_t)ceil(len / sp);
        for (it = 0; it < nt; ++it) {
            double t = ((double)it + synth_uniform(r)) / (double)nt, u = u0 + t * (u1 - u0), v = v0 + t * (v1 - v0);
            double x, y, lo, hi, n, xi, yi, ui, vi;
            const synth_unit *U;
            int f, nz, iz;
            synth_city_to_world(B, u, v, &x, &y);
            synth_city_to_world(B, u + 0.01 * nu, v + 0.01 * nv, &xi, &yi);
            U = synth_city_unit_at(s, B, xi, yi, &ui, &vi);
            if (!U) continue;
            hi = synth_unit_roof(U, ui, vi, &f);
            if (side < 4) lo = synth_city_terrain_z(s, x, y);
            else {
                double xo, yo, uo, vo;
                const synth_unit *O;
                synth_city_to_world(B, u - 0.01, v, &xo, &yo);
                O = synth_city_unit_at(s, B, xo, yo, &uo, &vo);
                if (!O) continue;
                lo = synth_unit_roof(O, uo, vo, &f);
                if (lo > hi) { double q = lo; lo = hi; hi = q; }
            }
            if (synth_city_occluded(s, x, y)) continue;
            n = (hi - lo) / sp;
            nz = (int)floor(n + synth_uniform(r));
            for (iz = 0; iz < nz; ++iz) {
                double z = lo + synth_uniform(r) * (hi - lo);
                size_t tt;
                int hidden = 0;
                for (tt = 0; tt < s->tree_count && !hidden; ++tt) {
                    const synth_tree *T = &s->trees[tt];
                    double dx = x - T->x, dy = y - T->y;
                    if (dx * dx + dy * dy < T->radius * T->radius && z < T->z0 + T->top) hidden = 1;
                }
                if (hidden && synth_uniform(r) < 0.7) continue;
                if (synth_cpts_push(P, r, s->sigma, x, y, z, SYNTH_LAS_BUILDING, SYNTH_WALL, bi, 1, 1,
                                    (uint32_t)s->pulse_count++)) return -1;
            }
        }
    }
    return 0;
}

SYNTH_UNUSED static void synth_city_free(synth_city *s)
{
    if (!s) return;
    free(s->xyz); free(s->cls); free(s->true_cls); free(s->returns); free(s->surface); free(s->object);
    free(s->pulse); free(s->buildings); free(s->units); free(s->facets); free(s->trees); free(s->hedges);
    free(s->cars); free(s->occlusions);
    memset(s, 0, sizeof *s);
}

/* A wrong class next to the true one, as classifiers confuse them. */
static int synth_las_confuse(synth_rng *r, int c)
{
    static const unsigned char table[8][3] = {
        {1, 1, 1}, {2, 4, 6}, {3, 6, 1}, {2, 4, 4}, {3, 5, 1}, {4, 6, 6}, {5, 2, 1}, {1, 2, 2}};
    int k = (int)(synth_uniform(r) * 3.0);
    if (c < 1 || c > 7) return SYNTH_LAS_OTHER;
    return table[c][k > 2 ? 2 : k];
}

/* Grid cell (row-major) of world (x, y), clamped to the grid. */
static size_t synth_city_cell(const synth_city *s, double cell, size_t nx, size_t ny, double x, double y)
{
    double fx = floor((x - s->offset[0]) / cell), fy = floor((y - s->offset[1]) / cell);
    size_t ix = fx <= 0 ? 0 : fx >= (double)(nx - 1) ? nx - 1 : (size_t)fx;
    size_t iy = fy <= 0 ? 0 : fy >= (double)(ny - 1) ? ny - 1 : (size_t)fy;
    return iy * nx + ix;
}

/* Relabels `budget` points in discs of 1 to 3 m: inside each, the points of the centre's true
 * class take one wrong neighbouring class. Returns 0, or -1 when out of memory. */
static int synth_city_error_patches(synth_city *s, synth_rng *r, size_t budget)
{
    const double cell = 3.0;
    size_t n = s->point_count, nx, ny, nc, i, done = 0, tries = 0, *start, *idx;
    if (budget == 0 || n == 0) return 0;
    nx = (size_t)ceil(s->size[0] / cell) + 1; ny = (size_t)ceil(s->size[1] / cell) + 1; nc = nx * ny;
    start = SYNTH_CAST(size_t *, calloc(nc + 1, sizeof(size_t)));
    idx = SYNTH_CAST(size_t *, malloc(n * sizeof(size_t)));
    if (!start || !idx) { free(start); free(idx); return -1; }
#define SYNTH_CELL(k) (synth_city_cell(s, cell, nx, ny, s->xyz[3 * (k)], s->xyz[3 * (k) + 1]))
    for (i = 0; i < n; ++i) start[SYNTH_CELL(i) + 1]++;
    for (i = 0; i < nc; ++i) start[i + 1] += start[i];
    for (i = 0; i < n; ++i) idx[start[SYNTH_CELL(i)]++] = i;
    for (i = nc; i > 0; --i) start[i] = start[i - 1];
    start[0] = 0;
#undef SYNTH_CELL
    while (done < budget && tries++ < 4 * budget + 100) {
        size_t c = (size_t)(synth_uniform(r) * (double)n) % n, cx, cy, x0, x1, y0, y1, gx, gy, j;
        int t = s->true_cls[c], w;
        double rad = synth_range(r, 0.5, 1.5), px = s->xyz[3 * c], py = s->xyz[3 * c + 1];
        if (s->cls[c] != t || t == SYNTH_LAS_NOISE) continue;
        w = synth_las_confuse(r, t);
        cx = synth_city_cell(s, cell, nx, ny, px, py) % nx; cy = synth_city_cell(s, cell, nx, ny, px, py) / nx;
        x0 = cx ? cx - 1 : 0; x1 = cx + 1 < nx ? cx + 1 : nx - 1;
        y0 = cy ? cy - 1 : 0; y1 = cy + 1 < ny ? cy + 1 : ny - 1;
        for (gy = y0; gy <= y1 && done < budget; ++gy)
            for (gx = x0; gx <= x1 && done < budget; ++gx)
                for (j = start[gy * nx + gx]; j < start[gy * nx + gx + 1] && done < budget; ++j) {
                    size_t k = idx[j];
                    double dx = s->xyz[3 * k] - px, dy = s->xyz[3 * k + 1] - py;
                    if (s->true_cls[k] != t || s->cls[k] != t || dx * dx + dy * dy > rad * rad) continue;
                    s->cls[k] = (uint8_t)w;
                    done++;
                }
    }
    free(start); free(idx);
    return 0;
}

/* A random angle on the scene's street grid (two perpendicular directions, a little spread). */
static double synth_city_angle(synth_rng *r, double street)
{
    return street + (synth_uniform(r) < 0.5 ? 0.0 : 1.5707963267948966) + 0.05 * synth_gauss(r);
}

/* Builds a realistic scene; returns 0, or -1 when out of memory (then *s is zeroed). */
SYNTH_UNUSED static int synth_city_make(const synth_city_options *o, synth_city *s)
{
    synth_rng r;
    synth_cpts P;
    synth_obb *obs = NULL;
    size_t nobs = 0, fcap = 0, i, nx, ny, ix, iy;
    double street, sp, ox, oy;
    int houses = o->houses > 0 ? o->houses : 0, rows = o->rows > 0 ? o->rows : 0, towers = o->towers > 0 ? o->towers : 0;
    int ntrees = o->trees > 0 ? o->trees : 0, k, tries;
    size_t maxunits = (size_t)houses * 2 + (size_t)rows * (size_t)(o->row_units > 0 ? o->row_units : 8) + (size_t)towers;
    memset(s, 0, sizeof *s);
    memset(&P, 0, sizeof P);
    r.s = o->seed * 0xD1B54A32D192ED03ULL + 0x8CB92BA72F3D8DD7ULL;
    if (!r.s) r.s = 1;
    s->size[0] = o->size_x > 10.0 ? o->size_x : 10.0;
    s->size[1] = o->size_y > 10.0 ? o->size_y : 10.0;
    s->offset[0] = o->offset_x; s->offset[1] = o->offset_y; s->offset[2] = o->offset_z;
    ox = o->offset_x; oy = o->offset_y;
    s->bounds[0] = ox; s->bounds[1] = oy; s->bounds[2] = ox + s->size[0]; s->bounds[3] = oy + s->size[1];
    s->sigma = o->sigma > 0 ? o->sigma : 0.0;
    s->spacing = 1.0 / sqrt(o->density > 0 ? o->density : 12.0);
    s->class_error = o->class_error > 0 ? (o->class_error < 1 ? o->class_error : 1.0) : 0.0;
    s->error_patches = o->error_patches > 0 ? (o->error_patches < 1 ? o->error_patches : 1.0) : 0.0;
    s->beam_radius = o->beam_radius > 0 ? o->beam_radius : 0.0;
    s->slope = o->slope > 0 ? (o->slope < 0.15 ? o->slope : 0.15) : 0.0;
    s->slope_dir = synth_range(&r, 0.0, 6.283185307179586);
    s->undulation = o->undulation > 0 ? o->undulation : 0.0;
    {   /* three waves of 60 to 200 m with amplitudes summing to half the peak-to-peak height */
        double w[3], sum = 0;
        for (k = 0; k < 3; ++k) { w[k] = synth_range(&r, 0.3, 1.0); sum += w[k]; }
        for (k = 0; k < 3; ++k) {
            double len = synth_range(&r, 60.0, 200.0), dir = synth_range(&r, 0.0, 6.283185307179586);
            s->wave[k][0] = 6.283185307179586 / len * cos(dir);
            s->wave[k][1] = 6.283185307179586 / len * sin(dir);
            s->wave[k][2] = synth_range(&r, 0.0, 6.283185307179586);
            s->wave[k][3] = 0.5 * s->undulation * w[k] / sum;
        }
    }
    street = o->align ? s->slope_dir : synth_range(&r, 0.0, 1.5707963267948966);
    obs = SYNTH_CAST(synth_obb *, malloc((maxunits + (size_t)ntrees + (size_t)(o->hedges > 0 ? o->hedges : 0) +
                                          (size_t)(o->cars > 0 ? o->cars : 0) + 2) * sizeof *obs));
    s->buildings = SYNTH_CAST(synth_city_building *, calloc((size_t)(houses + rows + towers) + 1, sizeof *s->buildings));
    s->units = SYNTH_CAST(synth_unit *, calloc(maxunits + 1, sizeof *s->units));
    s->trees = SYNTH_CAST(synth_tree *, calloc((size_t)ntrees + 1, sizeof *s->trees));
    s->hedges = SYNTH_CAST(synth_box *, calloc((size_t)(o->hedges > 0 ? o->hedges : 0) + 1, sizeof *s->hedges));
    s->cars = SYNTH_CAST(synth_box *, calloc((size_t)(o->cars > 0 ? o->cars : 0) + 1, sizeof *s->cars));
    s->occlusions = SYNTH_CAST(double (*)[3], calloc((size_t)(o->occlusions > 0 ? o->occlusions : 0) + 1, sizeof *s->occlusions));
    if (!obs || !s->buildings || !s->units || !s->trees || !s->hedges || !s->cars || !s->occlusions) goto fail;

    if (o->canal) { /* a straight canal 8 to 14 m wide through the middle part of the scene */
        double cx = synth_range(&r, 0.35, 0.65) * s->size[0], cy = synth_range(&r, 0.35, 0.65) * s->size[1];
        double ang = synth_city_angle(&r, street), len = 2.0 * (s->size[0] + s->size[1]);
        s->canal = 1;
        s->water.cx = cx + ox; s->water.cy = cy + oy; s->water.angle = ang;
        s->water.lx = len; s->water.ly = synth_range(&r, 8.0, 14.0);
        obs[nobs++] = synth_obb_make(cx, cy, ang, 0.5 * len, 0.5 * s->water.ly, SYNTH_OBB_WATER);
    }
    for (k = 0; k < rows + houses + towers; ++k) { /* rows first: they need the most room; towers last */
        synth_city_building *B = &s->buildings[s->building_count];
        int row = k < rows, tower = k >= rows + houses, nu, u;
        double widths[8], wx = 0, wy, ang = 0, cx = 0, cy = 0;
        synth_obb box;
        memset(B, 0, sizeof *B);
        if (row) {
            nu = o->row_units > 0 ? o->row_units : 3 + (int)(synth_uniform(&r) * 6.0);
            if (nu > 8) nu = 8;
            for (u = 0; u < nu; ++u) { widths[u] = synth_range(&r, 5.0, 8.0); wx += widths[u]; }
            wy = synth_range(&r, 9.0, 12.0);
        } else if (tower) {
            nu = 1;
            wx = wy = widths[0] = synth_range(&r, 6.0, 8.0);
        } else {
            double a = synth_range(&r, 9.0, 16.0), c = synth_range(&r, 0.4, 0.6);
            nu = synth_uniform(&r) < 0.4 ? 2 : 1;
            wy = synth_range(&r, 8.0, 12.0);
            if (nu == 2) { widths[0] = c * a; widths[1] = a - c * a; } else widths[0] = a;
            wx = a;
        }
        for (tries = 0; tries < 300; ++tries) {
            ang = o->align ? street : synth_city_angle(&r, street);
            cx = synth_range(&r, 0.0, s->size[0]); cy = synth_range(&r, 0.0, s->size[1]);
            box = synth_obb_make(cx, cy, ang, 0.5 * wx, 0.5 * wy, SYNTH_OBB_BUILDING);
            if (synth_obb_inside(s, &box, 2.0) && synth_obb_free(obs, nobs, &box, SYNTH_OBB_WATER | SYNTH_OBB_BUILDING, 4.0, -1)) break;
        }
        if (tries == 300) continue;
        obs[nobs++] = box;
        B->row = row; B->unit_begin = (int)s->unit_count; B->unit_count = nu;
        B->cx = cx + ox; B->cy = cy + oy; B->angle = ang; B->wx = wx; B->wy = wy;
        {
            static const double cu[4] = {0, 1, 1, 0}, cv[4] = {0, 0, 1, 1};
            int c;
            B->bbox[0] = B->bbox[1] = HUGE_VAL; B->bbox[2] = B->bbox[3] = -HUGE_VAL;
            for (c = 0; c < 4; ++c) {
                synth_city_to_world(B, cu[c] * wx, cv[c] * wy, &B->poly[c][0], &B->poly[c][1]);
                if (B->poly[c][0] < B->bbox[0]) B->bbox[0] = B->poly[c][0];
                if (B->poly[c][1] < B->bbox[1]) B->bbox[1] = B->poly[c][1];
                if (B->poly[c][0] > B->bbox[2]) B->bbox[2] = B->poly[c][0];
                if (B->poly[c][1] > B->bbox[3]) B->bbox[3] = B->poly[c][1];
            }
        }
        {
            double at = 0;
            for (u = 0; u < nu; ++u) {
                synth_unit *U = &s->units[s->unit_count++];
                double x, y;
                memset(U, 0, sizeof *U);
                U->building = (int)s->building_count;
                U->ox = at; U->oy = 0; U->sx = widths[u]; U->sy = wy; at += widths[u];
                U->ridge_u = row ? 1 : U->sx >= U->sy;
                synth_city_to_world(B, U->ox + 0.5 * U->sx, 0.5 * wy, &x, &y);
                U->base = synth_city_terrain_z(s, x, y);
                if (row) {
                    unsigned m = o->roof_mask & (SYNTH_ROOF_FLAT | SYNTH_ROOF_GABLED | SYNTH_ROOF_SHED);
                    synth_unit_roof_type(&r, U, m ? m : (unsigned)SYNTH_ROOF_GABLED, 5.0, 10.0);
                } else if (tower) {
                    synth_unit_roof_type(&r, U, SYNTH_ROOF_FLAT, 10.0, 16.0);
                    U->spire = synth_range(&r, 8.0, 14.0);
                    /* a gallery around the spire's foot, or a cone out almost to the corners */
                    U->spire_r = o->spire_covers ? 0.55 * U->sx : 0.5 * U->sx - 0.3;
                } else synth_unit_roof_type(&r, U, o->roof_mask, 3.0, 8.0);
                if (u > 0) synth_unit_stack(&r, U - 1, U);
            }
        }
        s->building_count++;
    }
    for (k = 0; k < ntrees; ++k) {
        synth_tree *T = &s->trees[s->tree_count];
        int touch = k < o->trees_touching && s->building_count > 0;
        long skip = -1;
        memset(T, 0, sizeof *T);
        T->touches = -1;
        for (tries = 0; tries < 300; ++tries) {
            double tx, ty;
            synth_obb crown, trunk;
            T->top = synth_range(&r, 3.0, 20.0);
            T->radius = T->top * 0.22 + synth_range(&r, 0.5, 1.8);
            if (T->radius < 2.0) T->radius = 2.0;
            if (T->radius > 6.0) T->radius = 6.0;
            T->cone = synth_uniform(&r) < 0.3;
            if (touch) { /* trunk outside a wall, the crown over the roof edge */
                int bi = (int)(synth_uniform(&r) * (double)s->building_count) % (int)s->building_count, side = (int)(synth_uniform(&r) * 4.0) % 4;
                const synth_city_building *B = &s->buildings[bi];
                double u = synth_range(&r, 0.2, 0.8), d, uu, vv, roof_top = -HUGE_VAL;
                int q;
                T->radius = synth_range(&r, 3.0, 5.5);
                d = 0.4 * T->radius;
                uu = side == 0 ? u * B->wx : side == 1 ? B->wx + d : side == 2 ? u * B->wx : -d;
                vv = side == 0 ? -d : side == 1 ? u * B->wy : side == 2 ? B->wy + d : u * B->wy;
                synth_city_to_world(B, uu, vv, &tx, &ty);
                tx -= ox; ty -= oy;
                for (q = 0; q < B->unit_count; ++q) {
                    const synth_unit *U = &s->units[B->unit_begin + q];
                    if (U->base + U->h + U->rise > roof_top) roof_top = U->base + U->h + U->rise;
                }
                T->z0 = synth_city_terrain_z(s, tx + ox, ty + oy);
                T->top = roof_top - T->z0 + synth_range(&r, 1.0, 4.0);
                if (T->top > 20.0) T->top = 20.0;
                T->cone = 0;
                T->touches = bi;
                skip = -1;
                for (q = 0; q < (int)nobs; ++q) /* the obstacle of building bi */
                    if (obs[q].kind == SYNTH_OBB_BUILDING && fabs(obs[q].cx + ox - B->cx) < 1e-9 && fabs(obs[q].cy + oy - B->cy) < 1e-9) skip = q;
            } else {
                tx = synth_range(&r, 0.0, s->size[0]); ty = synth_range(&r, 0.0, s->size[1]);
                T->z0 = synth_city_terrain_z(s, tx + ox, ty + oy);
            }
            T->base = T->top * synth_range(&r, 0.2, 0.45);
            if (T->base < 1.0) T->base = 1.0;
            crown = synth_obb_make(tx, ty, 0.0, 0.7 * T->radius, 0.7 * T->radius, 0);
            trunk = synth_obb_make(tx, ty, 0.0, 0.4, 0.4, SYNTH_OBB_TRUNK);
            if (tx < 1.0 || ty < 1.0 || tx > s->size[0] - 1.0 || ty > s->size[1] - 1.0) continue;
            if (!synth_obb_free(obs, nobs, &trunk, SYNTH_OBB_WATER | SYNTH_OBB_BUILDING, 0.8, -1)) continue;
            if (!synth_obb_free(obs, nobs, &trunk, SYNTH_OBB_TRUNK, 1.5, -1)) continue;
            if (!synth_obb_free(obs, nobs, &crown, SYNTH_OBB_WATER | SYNTH_OBB_BUILDING, 0.5, skip)) continue;
            T->x = tx + ox; T->y = ty + oy;
            obs[nobs++] = trunk;
            s->tree_count++;
            break;
        }
    }
    for (k = 0; k < o->hedges + o->cars; ++k) {
        int car = k >= o->hedges;
        synth_box *H = car ? &s->cars[s->car_count] : &s->hedges[s->hedge_count];
        for (tries = 0; tries < 300; ++tries) {
            synth_obb box;
            double cx = synth_range(&r, 0.0, s->size[0]), cy = synth_range(&r, 0.0, s->size[1]);
            H->angle = synth_city_angle(&r, street);
            if (car) { H->lx = 4.5; H->ly = 1.8; H->h = 1.5; }
            else { H->lx = synth_range(&r, 5.0, 18.0); H->ly = synth_range(&r, 0.8, 1.5); H->h = synth_range(&r, 1.0, 2.0); }
            box = synth_obb_make(cx, cy, H->angle, 0.5 * H->lx, 0.5 * H->ly, car ? SYNTH_OBB_CAR : SYNTH_OBB_HEDGE);
            if (!synth_obb_inside(s, &box, 1.0)) continue;
            if (!synth_obb_free(obs, nobs, &box, SYNTH_OBB_WATER | SYNTH_OBB_BUILDING, 1.5, -1)) continue;
            if (!synth_obb_free(obs, nobs, &box, SYNTH_OBB_TRUNK | SYNTH_OBB_HEDGE | SYNTH_OBB_CAR, 0.6, -1)) continue;
            H->cx = cx + ox; H->cy = cy + oy;
            H->z0 = synth_city_terrain_z(s, H->cx, H->cy);
            obs[nobs++] = box;
            if (car) s->car_count++; else s->hedge_count++;
            break;
        }
    }
    for (k = 0; k < o->occlusions; ++k) { /* beside a tall object, or on a lower roof by a step */
        double *D = s->occlusions[s->occlusion_count], rad = synth_range(&r, 1.5, 4.0);
        size_t nobj = s->building_count + s->tree_count;
        if (nobj == 0) {
            D[0] = ox + synth_uniform(&r) * s->size[0]; D[1] = oy + synth_uniform(&r) * s->size[1];
        } else {
            size_t pick = (size_t)(synth_uniform(&r) * (double)nobj) % nobj;
            double ang = synth_range(&r, 0.0, 6.283185307179586);
            if (pick < s->building_count) {
                const synth_city_building *B = &s->buildings[pick];
                if (B->unit_count > 1 && synth_uniform(&r) < 0.5) {
                    int u = 1 + (int)(synth_uniform(&r) * (double)(B->unit_count - 1)) % (B->unit_count - 1);
                    const synth_unit *A = &s->units[B->unit_begin + u - 1], *C = &s->units[B->unit_begin + u];
                    double side = A->base + A->h < C->base + C->h ? -1.0 : 1.0;
                    rad = synth_range(&r, 1.0, 2.0);
                    synth_city_to_world(B, C->ox + side * 0.8 * rad, synth_range(&r, 0.2, 0.8) * B->wy, &D[0], &D[1]);
                } else {
                    double ext = 0.5 * sqrt(B->wx * B->wx + B->wy * B->wy);
                    double dx = cos(ang), dy = sin(ang), u, v, t = ext;
                    while (t > 0 && synth_city_unit_at(s, B, B->cx + dx * t, B->cy + dy * t, &u, &v) == NULL) t -= 0.1;
                    D[0] = B->cx + dx * (t + 0.5 * rad); D[1] = B->cy + dy * (t + 0.5 * rad);
                }
            } else {
                const synth_tree *T = &s->trees[pick - s->building_count];
                D[0] = T->x + cos(ang) * (T->radius + 0.5 * rad); D[1] = T->y + sin(ang) * (T->radius + 0.5 * rad);
            }
        }
        D[2] = rad;
        s->occlusion_count++;
    }
    for (i = 0; i < s->building_count; ++i)
        if (synth_city_add_facets(s, &fcap, (int)i)) goto fail;

    sp = s->spacing;
    nx = (size_t)ceil(s->size[0] / sp); ny = (size_t)ceil(s->size[1] / sp);
    for (iy = 0; iy < ny; ++iy)
        for (ix = 0; ix < nx; ++ix) {
            double x = ox + ((double)ix + synth_uniform(&r)) * sp, y = oy + ((double)iy + synth_uniform(&r)) * sp;
            if (x > ox + s->size[0] || y > oy + s->size[1]) continue;
            if (synth_city_pulse(s, &P, &r, x, y, (uint32_t)s->pulse_count++)) goto fail;
        }
    if (o->wall_ratio > 0)
        for (i = 0; i < s->building_count; ++i)
            if (synth_city_walls(s, &P, &r, (int)i, o->wall_ratio / (sp * sp))) goto fail;
    if (o->outlier_fraction > 0) { /* multipath below the ground, birds and haze above */
        size_t n = (size_t)(o->outlier_fraction * (double)P.n);
        for (i = 0; i < n; ++i) {
            double x = ox + synth_uniform(&r) * s->size[0], y = oy + synth_uniform(&r) * s->size[1];
            double z = synth_city_terrain_z(s, x, y) + (synth_uniform(&r) < 0.6 ? -synth_range(&r, 0.5, 5.0) : synth_range(&r, 25.0, 60.0));
            if (synth_cpts_push(&P, &r, 0.0, x, y, z, SYNTH_LAS_NOISE, SYNTH_OUTLIER, -1, 1, 1, (uint32_t)s->pulse_count++)) goto fail;
        }
    }
    s->point_count = P.n;
    s->xyz = P.xyz; s->true_cls = P.cls; s->returns = P.ret; s->surface = P.surface; s->object = P.object;
    s->pulse = P.pulse;
    memset(&P, 0, sizeof P);
    s->cls = SYNTH_CAST(uint8_t *, malloc(s->point_count + 1));
    if (!s->cls) goto fail;
    memcpy(s->cls, s->true_cls, s->point_count);
    {   /* patches first, then independent errors at the rate that makes up the rest */
        double e = s->class_error, p = s->error_patches, q = e * p < 1.0 ? e * (1.0 - p) / (1.0 - e * p) : 0.0;
        if (synth_city_error_patches(s, &r, (size_t)(e * p * (double)s->point_count + 0.5))) goto fail;
        for (i = 0; i < s->point_count; ++i) {
            double u = synth_uniform(&r);
            if (u < q && s->cls[i] == s->true_cls[i]) s->cls[i] = (uint8_t)synth_las_confuse(&r, s->true_cls[i]);
        }
    }
    free(obs);
    return 0;
fail:
    free(obs);
    synth_cpts_free(&P);
    synth_city_free(s);
    return -1;
}

/* Special scene `kind` (SYNTH_SCENE_*) at `density` pulses per m^2 (0: the scene's default);
 * returns 0, or -1 (unknown kind or out of memory; *s zeroed). */
SYNTH_UNUSED static int synth_city_make_scene(int kind, unsigned long long seed, double density, synth_city *s)
{
    synth_city_options o;
    memset(s, 0, sizeof *s);
    if (synth_city_scene_options(kind, seed, &o)) return -1;
    if (density > 0) o.density = density;
    return synth_city_make(&o, s);
}

/* A view of the points as a psimp_pointcloud: xyz, classification = the classes with errors,
 * labels = the true surface; no normals. Do not free it; valid while s lives. */
/* Keeps the points whose coordinate `axis` (0: x, 1: y) lies below `at`, as the edge of a tile
 * cuts a survey (and the buildings on it): every per-point array is compacted in place; the
 * objects and the truth stay whole. Returns the points kept. */
SYNTH_UNUSED static size_t synth_city_crop(synth_city *s, int axis, double at)
{
    size_t i, n = 0;
    for (i = 0; i < s->point_count; ++i) {
        if (!(s->xyz[3 * i + axis] < at)) continue;
        memmove(s->xyz + 3 * n, s->xyz + 3 * i, 3 * sizeof(double));
        s->cls[n] = s->cls[i];
        s->true_cls[n] = s->true_cls[i];
        s->returns[n] = s->returns[i];
        s->surface[n] = s->surface[i];
        s->object[n] = s->object[i];
        s->pulse[n] = s->pulse[i];
        n++;
    }
    s->point_count = n;
    return n;
}

SYNTH_UNUSED static psimp_pointcloud synth_city_cloud(const synth_city *s)
{
    psimp_pointcloud c;
    memset(&c, 0, sizeof c);
    c.count = s->point_count;
    c.xyz = s->xyz;
    c.classification = s->cls;
    c.returns = s->returns;
    c.labels = s->surface;
    return c;
}

/* True planar regions of all buildings. */
SYNTH_UNUSED static size_t synth_city_planar_regions(const synth_city *s)
{
    size_t i, n = 0;
    for (i = 0; i < s->building_count; ++i) n += (size_t)s->buildings[i].planar_regions;
    return n;
}

/* ---- writers ---- */
static void synth_put16(unsigned char *p, unsigned v) { p[0] = (unsigned char)(v & 255u); p[1] = (unsigned char)((v >> 8) & 255u); }
static void synth_put32(unsigned char *p, unsigned long v)
{
    int k;
    for (k = 0; k < 4; ++k) p[k] = (unsigned char)((v >> (8 * k)) & 255u);
}
static void synth_putf64(unsigned char *p, double d)
{
    unsigned long long u;
    int k;
    memcpy(&u, &d, 8);
    for (k = 0; k < 8; ++k) p[k] = (unsigned char)((u >> (8 * k)) & 255u);
}
/* Scaled integer coordinate of v (two's complement int32 bits). */
static unsigned long synth_las_coord(double v, double offset, double scale)
{
    double q = floor((v - offset) / scale + 0.5);
    long long i = (long long)q;
    return (unsigned long)((unsigned long long)i & 0xFFFFFFFFULL);
}

/* Writes the points as LAS 1.2, point format 1 (28-byte records: scaled x y z, intensity 0,
 * return number and number of returns, class (with errors, or the true class when use_true),
 * GPS time = pulse index in microseconds). scale <= 0 means 0.001 (millimetres); the offsets
 * are the minima rounded down to whole metres. Returns 0, or -1 (cannot write, or a coordinate
 * does not fit the 32-bit scaled range). */
SYNTH_UNUSED static int synth_city_save_las(const synth_city *s, const char *path, double scale, int use_true)
{
    unsigned char h[227], rec[28];
    double mn[3], mx[3], off[3];
    unsigned long by_return[5] = {0, 0, 0, 0, 0};
    size_t i;
    int k;
    FILE *f;
    if (!(scale > 0)) scale = 0.001;
    for (k = 0; k < 3; ++k) { mn[k] = HUGE_VAL; mx[k] = -HUGE_VAL; }
    for (i = 0; i < s->point_count; ++i) {
        int rn = s->returns[i] & 15;
        for (k = 0; k < 3; ++k) {
            if (s->xyz[3 * i + k] < mn[k]) mn[k] = s->xyz[3 * i + k];
            if (s->xyz[3 * i + k] > mx[k]) mx[k] = s->xyz[3 * i + k];
        }
        if (rn >= 1 && rn <= 5) by_return[rn - 1]++;
    }
    if (s->point_count == 0) for (k = 0; k < 3; ++k) mn[k] = mx[k] = 0.0;
    for (k = 0; k < 3; ++k) {
        off[k] = floor(mn[k]);
        if ((mx[k] - off[k]) / scale > 2147483000.0) return -1;
        mn[k] = off[k] + scale * floor((mn[k] - off[k]) / scale + 0.5);
        mx[k] = off[k] + scale * floor((mx[k] - off[k]) / scale + 0.5);
    }
    memset(h, 0, sizeof h);
    memcpy(h, "LASF", 4);
    h[24] = 1; h[25] = 2;
    memcpy(h + 26, "polysimp synth", 14);
    memcpy(h + 58, "psimp_synth.h", 13);
    synth_put16(h + 94, 227);
    synth_put32(h + 96, 227);
    synth_put32(h + 100, 0);
    h[104] = 1;
    synth_put16(h + 105, 28);
    if (s->point_count > 0xFFFFFFFFul) return -1;
    synth_put32(h + 107, (unsigned long)s->point_count);
    for (k = 0; k < 5; ++k) synth_put32(h + 111 + 4 * k, by_return[k]);
    for (k = 0; k < 3; ++k) { synth_putf64(h + 131 + 8 * k, scale); synth_putf64(h + 155 + 8 * k, off[k]); }
    for (k = 0; k < 3; ++k) { synth_putf64(h + 179 + 16 * k, mx[k]); synth_putf64(h + 187 + 16 * k, mn[k]); }
    f = fopen(path, "wb");
    if (!f) return -1;
    if (fwrite(h, 1, sizeof h, f) != sizeof h) { fclose(f); return -1; }
    for (i = 0; i < s->point_count; ++i) {
        int rn = s->returns[i] & 15, nr = s->returns[i] >> 4;
        memset(rec, 0, sizeof rec);
        for (k = 0; k < 3; ++k) synth_put32(rec + 4 * k, synth_las_coord(s->xyz[3 * i + k], off[k], scale));
        rec[14] = (unsigned char)((rn & 7) | ((nr & 7) << 3));
        rec[15] = (unsigned char)((use_true ? s->true_cls[i] : s->cls[i]) & 31);
        synth_putf64(rec + 20, 1e-6 * (double)s->pulse[i]);
        if (fwrite(rec, 1, sizeof rec, f) != sizeof rec) { fclose(f); return -1; }
    }
    return fclose(f) == 0 ? 0 : -1;
}

/* Writes the ground truth as text: a summary line per building and tree, then one line per point
 * in point order: "true_class class surface object return number_of_returns". Returns 0 or -1. */
SYNTH_UNUSED static int synth_city_save_truth(const synth_city *s, const char *path)
{
    FILE *f = fopen(path, "w");
    size_t i;
    if (!f) return -1;
    fprintf(f, "# synth_city truth: surface >= 0 roof facet, -2 ground, -3 outlier, -4 wall, -5 tree, -6 hedge, -7 car\n");
    fprintf(f, "buildings %zu planar_regions %zu\n", s->building_count, synth_city_planar_regions(s));
    for (i = 0; i < s->building_count; ++i) {
        const synth_city_building *B = &s->buildings[i];
        fprintf(f, "building %zu units %d row %d roof_planes %d wall_planes %d planar_regions %d\n", i, B->unit_count,
                B->row, B->roof_planes, B->wall_planes, B->planar_regions);
    }
    fprintf(f, "trees %zu\n", s->tree_count);
    for (i = 0; i < s->tree_count; ++i) {
        const synth_tree *T = &s->trees[i];
        fprintf(f, "tree %zu x %.3f y %.3f z0 %.3f base %.3f top %.3f radius %.3f cone %d touches %d\n", i, T->x, T->y,
                T->z0, T->base, T->top, T->radius, T->cone, T->touches);
    }
    fprintf(f, "hedges %zu cars %zu canal %d occlusions %zu\n", s->hedge_count, s->car_count, s->canal, s->occlusion_count);
    fprintf(f, "points %zu\n", s->point_count);
    for (i = 0; i < s->point_count; ++i)
        fprintf(f, "%d %d %ld %ld %d %d\n", s->true_cls[i], s->cls[i], (long)s->surface[i], (long)s->object[i],
                s->returns[i] & 15, s->returns[i] >> 4);
    return fclose(f) == 0 ? 0 : -1;
}
#endif /* PSIMP_SYNTH_H */
