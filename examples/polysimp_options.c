/* polysimp: one option vocabulary for every subcommand (declared in polysimp_cli.h).
 *
 * Each stage's options have one spelling and one check wherever a subcommand takes them: the
 * canonical names are those of `polysimp reconstruct`, the older spellings of `planes`,
 * `segments` and `partition` stay accepted as aliases (kept in the tables below, never in the
 * usage texts). A value out of range is an error naming the option and its range; 0 gives the
 * option's default wherever the library reads 0 so (most of them: derived from the data). */
#include "polysimp_cli.h"
#include <stdio.h>
#include <string.h>

/* How an option's value is checked. */
enum {
    CLI_CHECK_DEFAULT0 = 1, /* >= 0, 0 the default */
    CLI_CHECK_NONNEG = 2,   /* >= 0 */
    CLI_CHECK_ANY = 3,      /* any finite number */
    CLI_CHECK_ANGLE = 4,    /* degrees in [0, 90), 0 the default */
    CLI_CHECK_UNIT = 5,     /* [0, 1] */
    CLI_CHECK_ALPHA = 6     /* degrees in [0, 45) */
};

typedef struct cli_name { const char *name, *alias; } cli_name;

static int cli_is(const char *o, const cli_name *n) { return !strcmp(o, n->name) || (n->alias && !strcmp(o, n->alias)); }

/* Parses v into *out under `check`; prints the error and returns CLI_OPT_BAD when it fails. */
static int cli_value(const char *o, const char *v, int check, double *out)
{
    static const char *const range[] = {"", "a number >= 0 (0: the default)", "a number >= 0", "a number",
                                        "degrees from 0 (the default) to below 90", "a number from 0 to 1",
                                        "degrees from 0 to below 45"};
    double d;
    int ok;
    if (!cli_parse_double(o, v, &d)) return CLI_OPT_BAD;
    switch (check) {
    case CLI_CHECK_DEFAULT0: case CLI_CHECK_NONNEG: ok = d >= 0.0; break;
    case CLI_CHECK_ANGLE: ok = d >= 0.0 && d < 90.0; break;
    case CLI_CHECK_UNIT: ok = d >= 0.0 && d <= 1.0; break;
    case CLI_CHECK_ALPHA: ok = d >= 0.0 && d < 45.0; break;
    default: ok = 1; break;
    }
    if (!ok) { fprintf(stderr, "polysimp: %s takes %s, not '%s'\n", o, range[check], v); return CLI_OPT_BAD; }
    *out = d;
    return CLI_OPT_VALUE;
}

/* An integer in [lo, hi], or 0 (the default) when zero is set. */
static int cli_count(const char *o, const char *v, int lo, int hi, int zero, int *out)
{
    int k;
    if (!cli_parse_int(o, v, &k)) return CLI_OPT_BAD;
    if ((k < lo || k > hi) && !(zero && k == 0)) {
        fprintf(stderr, "polysimp: %s takes a whole number from %d to %d%s, not '%s'\n", o, lo, hi,
                zero ? " (0: the default)" : "", v);
        return CLI_OPT_BAD;
    }
    *out = k;
    return CLI_OPT_VALUE;
}

int cli_option_common(const char *o, cli_common *c)
{
    if (!strcmp(o, "--stats")) c->stats = 1;
    else if (!strcmp(o, "--quiet")) c->quiet = 1;
    else if (!strcmp(o, "--ascii")) c->ascii = 1;
    else if (!strcmp(o, "--progress")) c->quiet = 0; /* graphcut's old flag: progress is on by default */
    else return CLI_OPT_NONE;
    return CLI_OPT_FLAG;
}

int cli_option_planes(const char *o, const char *v, psimp_plane_options *po)
{
    static const cli_name distance = {"--plane-distance", "--distance"}, angle = {"--plane-angle", "--angle"},
                          region = {"--min-region", "--min-size"};
    int k, r;
    if (!strcmp(o, "--pca-normals")) { po->normals = PSIMP_NORMALS_PCA; return CLI_OPT_FLAG; }
    if (!strcmp(o, "--no-orient")) { po->orientation = PSIMP_ORIENT_NONE; return CLI_OPT_FLAG; }
    if (cli_is(o, &distance)) return cli_value(o, v, CLI_CHECK_DEFAULT0, &po->distance_threshold);
    if (cli_is(o, &angle)) return cli_value(o, v, CLI_CHECK_ANGLE, &po->normal_threshold);
    if (!strcmp(o, "--spacing")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &po->spacing);
    if (!strcmp(o, "--noise")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &po->noise);
    if (!strcmp(o, "--k")) return cli_count(o, v, 3, 64, 1, &po->k);
    if (cli_is(o, &region)) {
        if ((r = cli_count(o, v, 3, 1000000000, 1, &k)) == CLI_OPT_VALUE) po->min_region_size = (size_t)k;
        return r;
    }
    return CLI_OPT_NONE;
}

int cli_option_segments(const char *o, const char *v, psimp_segment_options *so)
{
    static const cli_name length = {"--min-segment", "--min-length"}, outlines = {"--no-outlines", "--no-boundaries"};
    if (cli_is(o, &outlines)) { so->no_boundaries = 1; return CLI_OPT_FLAG; }
    if (cli_is(o, &length)) return cli_value(o, v, CLI_CHECK_DEFAULT0, &so->min_length);
    if (!strcmp(o, "--support")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &so->support_distance);
    if (!strcmp(o, "--gap")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &so->gap);
    if (!strcmp(o, "--segment-cell")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &so->boundary_cell);
    return CLI_OPT_NONE;
}

int cli_option_kinetic(const char *o, const char *v, psimp_kinetic_options *ko)
{
    static const cli_name margin = {"--box-margin", "--margin"};
    if (!strcmp(o, "--crossings")) return cli_count(o, v, 0, 1000000, 0, &ko->crossings);
    if (!strcmp(o, "--time-threshold")) return cli_value(o, v, CLI_CHECK_NONNEG, &ko->crossing_time_threshold);
    if (cli_is(o, &margin)) return cli_value(o, v, CLI_CHECK_NONNEG, &ko->box_margin);
    return CLI_OPT_NONE;
}

int cli_option_simplify(const char *o, const char *v, psimp_simplify_options *so)
{
    /* 0 on the command line turns the term off, as it always did; the library's 0 is its default */
    if (!strcmp(o, "--lambda1") || !strcmp(o, "--lambda2")) {
        double *w = o[8] == '1' ? &so->lambda1 : &so->lambda2;
        int r = cli_value(o, v, CLI_CHECK_NONNEG, w);
        if (r == CLI_OPT_VALUE && *w == 0.0) *w = -1.0;
        return r;
    }
    if (!strcmp(o, "--epsilon")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &so->epsilon);
    if (!strcmp(o, "--alpha-max")) return cli_value(o, v, CLI_CHECK_ALPHA, &so->alpha_max);
    if (!strcmp(o, "--l-min")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &so->l_min);
    return CLI_OPT_NONE;
}

int cli_option_lift(const char *o, const char *v, psimp_lift_options *lo)
{
    int r;
    if (!strcmp(o, "--no-ground")) { lo->no_ground = 1; return CLI_OPT_FLAG; }
    if (!strcmp(o, "--no-bottoms")) { lo->no_bottoms = 1; return CLI_OPT_FLAG; }
    if (!strcmp(o, "--no-peaks")) { lo->no_peaks = 1; return CLI_OPT_FLAG; }
    if (!strcmp(o, "--epsilon-z")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &lo->epsilon_z);
    if (!strcmp(o, "--mu")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &lo->mu);
    if (!strcmp(o, "--facade-floor")) return cli_value(o, v, CLI_CHECK_UNIT, &lo->facade_floor);
    if (!strcmp(o, "--snap-z")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &lo->snap_z);
    if (!strcmp(o, "--pairwise-cap")) return cli_value(o, v, CLI_CHECK_ANY, &lo->pairwise_cap);
    if (!strcmp(o, "--max-cycles")) return cli_count(o, v, 1, 1000000, 1, &lo->max_cycles);
    if (!strcmp(o, "--ground-z")) {
        if ((r = cli_value(o, v, CLI_CHECK_ANY, &lo->ground_z)) == CLI_OPT_VALUE) lo->ground_mode = PSIMP_GROUND_FIXED;
        return r;
    }
    return CLI_OPT_NONE;
}

int cli_option_ground(const char *o, const char *v, psimp_ground_options *go)
{
    if (!strcmp(o, "--ground-cell")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &go->cell);
    if (!strcmp(o, "--slope")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &go->slope);
    if (!strcmp(o, "--max-window")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &go->max_window);
    return CLI_OPT_NONE;
}

int cli_option_terrain(const char *o, const char *v, psimp_class_options *co)
{
    if (!strcmp(o, "--terrain-cell")) return cli_value(o, v, CLI_CHECK_DEFAULT0, &co->terrain_cell);
    return cli_option_ground(o, v, &co->ground);
}

void cli_usage_planes(FILE *f)
{
    fprintf(f, " planes:    --plane-distance F (m, max point-to-plane distance; 3 x the measured noise)\n"
               "            --plane-angle DEG (max normal deviation; from the noise, 15..45)\n"
               "            --min-region N (smallest region in points; max(10, 2 (k + 1)))\n"
               "            --k N (neighbours for normals and growth, 3..64; 10)  --spacing F (m)\n"
               "            --noise F (m; both measured)  --pca-normals (ignore the file's normals)\n"
               "            --no-orient (keep PCA normal signs; default: upwards, for aerial data)\n");
}
void cli_usage_segments(FILE *f)
{
    fprintf(f, " segments:  --min-segment F (m)  --support F (m)  --gap F (m)  --segment-cell F (m, the\n"
               "            outline grid)  --no-outlines (no region outlines, intersections and facades only)\n");
}
void cli_usage_kinetic(FILE *f)
{
    fprintf(f, " kinetic:   --crossings K (crossings before a segment stops; 0)  --time-threshold F (m;\n"
               "            still cross when the next intersection is nearer)  --box-margin F (m; 5%% of\n"
               "            the bounding box diagonal)\n");
}
void cli_usage_simplify(FILE *f)
{
    fprintf(f, " simplify:  --lambda1 F (m; 0 turns it off)  --lambda2 F (m^2; 0 turns it off)\n"
               "            --epsilon F (m, largest edge collapse)\n"
               "            --alpha-max DEG (deviation from 90 pulled to a right angle, below 45)\n"
               "            --l-min F (m, shortest relevant segment)\n");
}
void cli_usage_ground(FILE *f)
{
    fprintf(f, " ground:    --ground-cell F (m, filter grid; about 1)  --slope F (0.15)  --max-window F\n"
               "            (m, the largest building the filter removes; 20)\n");
}
void cli_usage_terrain(FILE *f)
{
    cli_usage_ground(f);
    fprintf(f, "            --terrain-cell F (m, terrain grid; about 1, at least 2 ground spacings)\n");
}
