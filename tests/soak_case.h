/* tests/soak_case.h - one randomized pipeline run of the soak (tests/soak.c): the scene and the
 * options drawn from a seed. Shared with the tests that keep the seeds the soak once failed on. */
#ifndef PSIMP_SOAK_CASE_H
#define PSIMP_SOAK_CASE_H
#include "polysimp.h"
#include "psimp_synth.h"
#include <math.h>
#include <stdio.h>
#include <string.h>

typedef struct soak_rng { unsigned long long s; } soak_rng;
static double soak_u(soak_rng *r) /* [0, 1) */
{
    r->s ^= r->s >> 12; r->s ^= r->s << 25; r->s ^= r->s >> 27;
    return (double)((r->s * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}
static double soak_range(soak_rng *r, double lo, double hi) { return lo + (hi - lo) * soak_u(r); }
static int soak_int(soak_rng *r, int lo, int hi) { return lo + (int)(soak_u(r) * (double)(hi - lo + 1)); }

/* One run's scene and options, all drawn from its seed. */
typedef struct soak_case {
    unsigned long long seed;
    int city;                 /* 0: synth buildings; 1: airborne scene */
    int buildings, kind, classes;
    double density, sigma, offset, size;
    psimp_reconstruct_options o;
    char text[512];           /* the drawn values, to print on failure */
} soak_case;

static void soak_draw(unsigned long long seed, soak_case *c)
{
    soak_rng r;
    psimp_reconstruct_options *o = &c->o;
    memset(c, 0, sizeof *c);
    c->seed = seed;
    r.s = seed * 0x9E3779B97F4A7C15ULL + 1;
    c->city = soak_u(&r) < 0.5;
    *o = psimp_reconstruct_options_default();
    if (c->city) {
        static const int kinds[4] = {SYNTH_SCENE_HOUSE_TREE, SYNTH_SCENE_ROW_SLOPE, SYNTH_SCENE_TREES, SYNTH_SCENE_TOWN};
        c->kind = kinds[soak_int(&r, 0, 3)];
        c->size = soak_range(&r, 25.0, 60.0);
        c->density = soak_range(&r, 2.0, 10.0);
        c->classes = soak_u(&r) < 0.5;
    } else {
        c->buildings = soak_int(&r, 1, 5);
        c->density = soak_range(&r, 2.0, 12.0);
        c->sigma = soak_range(&r, 0.005, 0.08);
        o->no_roles = soak_u(&r) < 0.5;
    }
    c->offset = soak_u(&r) < 0.25 ? 548875.0 + floor(soak_range(&r, 0.0, 1e5)) : 0.0;
    o->no_simplify = soak_u(&r) < 0.2;
    o->kinetic.crossings = soak_int(&r, 0, 2);
    o->simplify.lambda1 = soak_range(&r, 0.0, 1.5);
    o->simplify.lambda2 = soak_range(&r, 0.0, 40.0);
    o->lift.mu = soak_range(&r, 0.2, 1.5);
    o->lift.epsilon_z = soak_range(&r, 0.2, 1.0);
    o->planes.k = soak_int(&r, 6, 16);
    snprintf(c->text, sizeof c->text,
             "%s kind=%d buildings=%d classes=%d density=%.3f sigma=%.4f size=%.1f offset=%.0f no_roles=%d "
             "no_simplify=%d K=%d lambda1=%.3f lambda2=%.2f mu=%.3f eps_z=%.3f k=%d",
             c->city ? "city" : "buildings", c->kind, c->buildings, c->classes, c->density, c->sigma, c->size,
             c->offset, o->no_roles, o->no_simplify, o->kinetic.crossings, o->simplify.lambda1, o->simplify.lambda2,
             o->lift.mu, o->lift.epsilon_z, o->planes.k);
}

/* The run's scene: s or cs filled (free both with synth_free / synth_city_free), *cloud its points
 * (no labels; classes as drawn). Returns 0, or -1 when the generator ran out of memory. */
static int soak_scene(const soak_case *c, synth_scene *s, synth_city *cs, psimp_pointcloud *cloud)
{
    memset(s, 0, sizeof *s);
    memset(cs, 0, sizeof *cs);
    if (c->city) {
        synth_city_options so;
        synth_city_scene_options(c->kind, c->seed, &so);
        so.size_x = so.size_y = c->size;
        so.density = c->density;
        if (c->kind == SYNTH_SCENE_TOWN) { so.houses = 3; so.rows = 1; so.trees = 4; so.hedges = 2; so.cars = 2; so.canal = 0; }
        so.offset_x = c->offset;
        so.offset_y = c->offset ? 2 * c->offset : 0.0;
        if (synth_city_make(&so, cs) != 0) return -1;
        *cloud = synth_city_cloud(cs);
        if (!c->classes) cloud->classification = NULL;
    } else {
        synth_options so = synth_options_default();
        so.seed = c->seed;
        so.building_count = c->buildings;
        so.density = c->density;
        so.sigma = c->sigma;
        so.offset_x = c->offset;
        so.offset_y = c->offset ? 2 * c->offset : 0.0;
        if (synth_make(&so, s) != 0) return -1;
        *cloud = synth_cloud(s);
    }
    cloud->labels = NULL;
    return 0;
}
#endif
