/* tests/terrain_scene.h - a generated airborne-like tile for the ground filter and the terrain
 * model: sloped, undulating ground, flat-roofed boxes (buildings, with a few wall points), round
 * trees (points scattered through their crowns) and a few low outliers under the ground.
 * truth[i] = 2 for ground points, 1 for the rest. Deterministic for a given seed.
 * Used by tests/test_terrain.c and bench/bench_ground.c. */
#ifndef PSIMP_TERRAIN_SCENE_H
#define PSIMP_TERRAIN_SCENE_H
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct terrain_scene {
    size_t count;
    double *xyz;
    unsigned char *truth;
} terrain_scene;

static unsigned long long terrain_scene_rng;
static double terrain_scene_u(void)
{
    terrain_scene_rng ^= terrain_scene_rng >> 12;
    terrain_scene_rng ^= terrain_scene_rng << 25;
    terrain_scene_rng ^= terrain_scene_rng >> 27;
    return (double)((terrain_scene_rng * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

/* The true ground height: a slope of about 10% with 2 m undulations. */
static double terrain_scene_ground(double x, double y)
{
    return 20.0 + 0.08 * x + 0.05 * y + 2.0 * sin(x / 15.0) * cos(y / 20.0);
}

static int terrain_scene_push(terrain_scene *s, size_t *cap, double x, double y, double z, unsigned char t)
{
    if (s->count == *cap) {
        size_t nc = *cap ? 2 * *cap : 4096;
        double *nx = (double *)realloc(s->xyz, nc * 3 * sizeof(double));
        unsigned char *nt;
        if (!nx) return 0;
        s->xyz = nx;
        nt = (unsigned char *)realloc(s->truth, nc);
        if (!nt) return 0;
        s->truth = nt;
        *cap = nc;
    }
    s->xyz[3 * s->count] = x; s->xyz[3 * s->count + 1] = y; s->xyz[3 * s->count + 2] = z;
    s->truth[s->count++] = t;
    return 1;
}

/* A tile of side `size` metres at `density` points per m^2; returns 0 on allocation failure. */
static int terrain_scene_make(terrain_scene *s, double size, double density, unsigned long long seed)
{
    size_t cap = 0, i, nb, nt, np = (size_t)(size * size * density), b;
    double bx[64][4], bh[64];
    memset(s, 0, sizeof *s);
    terrain_scene_rng = seed ? seed : 1;
    nb = (size_t)(size * size / 1600.0); /* one building per 40 m x 40 m */
    if (nb > 64) nb = 64;
    for (b = 0; b < nb; ++b) { /* footprints 8 to 34 m, heights 4 to 16 m, kept apart by a grid */
        size_t per = (size_t)ceil(sqrt((double)nb)), gi = b % per, gj = b / per;
        double cw = size / (double)per, w = 8.0 + 26.0 * terrain_scene_u(), d = 8.0 + 20.0 * terrain_scene_u();
        double cx = cw * ((double)gi + 0.5), cy = cw * ((double)gj + 0.5);
        if (w > 0.8 * cw) w = 0.8 * cw;
        if (d > 0.8 * cw) d = 0.8 * cw;
        bx[b][0] = cx - w / 2; bx[b][1] = cy - d / 2; bx[b][2] = cx + w / 2; bx[b][3] = cy + d / 2;
        bh[b] = terrain_scene_ground(cx, cy) + 4.0 + 12.0 * terrain_scene_u();
    }
    for (i = 0; i < np; ++i) {
        double x = size * terrain_scene_u(), y = size * terrain_scene_u(), g = terrain_scene_ground(x, y);
        int inside = 0;
        for (b = 0; b < nb && !inside; ++b)
            if (x >= bx[b][0] && x <= bx[b][2] && y >= bx[b][1] && y <= bx[b][3]) inside = 1;
        if (inside) { if (!terrain_scene_push(s, &cap, x, y, bh[b - 1] + 0.03 * (terrain_scene_u() - 0.5), 1)) return 0; }
        else if (!terrain_scene_push(s, &cap, x, y, g + 0.04 * (terrain_scene_u() - 0.5), 2)) return 0;
    }
    for (b = 0; b < nb; ++b) { /* a few wall points, as airborne scans see them */
        size_t k, nw = (size_t)(2.0 * (bx[b][2] - bx[b][0] + bx[b][3] - bx[b][1]) * density * 0.1);
        for (k = 0; k < nw; ++k) {
            double t = terrain_scene_u(), x, y, g, z;
            if (k % 2) { x = bx[b][0] + t * (bx[b][2] - bx[b][0]); y = (k % 4 == 1) ? bx[b][1] : bx[b][3]; }
            else { y = bx[b][1] + t * (bx[b][3] - bx[b][1]); x = (k % 4 == 0) ? bx[b][0] : bx[b][2]; }
            g = terrain_scene_ground(x, y);
            z = g + 0.6 + (bh[b] - g - 0.6) * terrain_scene_u();
            if (!terrain_scene_push(s, &cap, x, y, z, 1)) return 0;
        }
    }
    nt = (size_t)(size * size / 150.0); /* trees: crowns of radius 2 to 5 m, 3 to 15 m high */
    for (i = 0; i < nt; ++i) {
        double cx = size * terrain_scene_u(), cy = size * terrain_scene_u(), rad = 2.0 + 3.0 * terrain_scene_u();
        double top = 3.0 + 12.0 * terrain_scene_u();
        size_t k, m = (size_t)(3.14159 * rad * rad * density * 0.6);
        int clear = 1;
        for (b = 0; b < nb; ++b)
            if (cx > bx[b][0] - rad && cx < bx[b][2] + rad && cy > bx[b][1] - rad && cy < bx[b][3] + rad) clear = 0;
        if (!clear) continue;
        for (k = 0; k < m; ++k) {
            double a = 6.2831853 * terrain_scene_u(), r = rad * sqrt(terrain_scene_u());
            double x = cx + r * cos(a), y = cy + r * sin(a), g = terrain_scene_ground(x, y);
            double z = g + 1.0 + (top - 1.0) * (0.4 + 0.6 * terrain_scene_u()) * (1.0 - 0.5 * r / rad);
            if (x < 0 || y < 0 || x > size || y > size) continue;
            if (!terrain_scene_push(s, &cap, x, y, z, 1)) return 0;
        }
    }
    for (i = 0; i < (size_t)(size * size / 500.0); ++i) { /* low outliers: 2 to 10 m under the ground, */
        double x = size * terrain_scene_u(), y = size * terrain_scene_u(); /* one in four with a second close by */
        if (!terrain_scene_push(s, &cap, x, y, terrain_scene_ground(x, y) - 2.0 - 8.0 * terrain_scene_u(), 1)) return 0;
        if (i % 4 == 0) {
            x += 0.5 + terrain_scene_u(); y += terrain_scene_u() - 0.5;
            if (x < size && y > 0 && y < size &&
                !terrain_scene_push(s, &cap, x, y, terrain_scene_ground(x, y) - 2.0 - 8.0 * terrain_scene_u(), 1)) return 0;
        }
    }
    return 1;
}

static void terrain_scene_free(terrain_scene *s)
{
    free(s->xyz);
    free(s->truth);
    memset(s, 0, sizeof *s);
}
#endif
