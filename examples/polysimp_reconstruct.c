/* polysimp reconstruct: a point cloud in, a concise LOD2 building mesh out (the whole pipeline).
 *
 *   polysimp reconstruct IN.ply|IN.obj|IN.xyz|IN.las|IN.laz -o OUT.obj|OUT.ply|OUT.city.json
 *            [--footprints FILE.geojson] [--no-simplify] [--svg PREFIX] [--stats] [--quiet] [stage options]
 *
 * psimp_reconstruct, with its stage callback timing each stage (the library reads no clock) and
 * drawing the partitions. --svg PREFIX writes PREFIX_before.svg
 * and PREFIX_after.svg (the partition before and after simplification) and PREFIX_mesh.svg (the
 * mesh seen from above at an angle). --stats prints one line per stage on stdout. */
#include "polysimp_cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct cli_rec_args {
    const char *in, *out, *svg, *class_property, *footprints;
    int stats, quiet, ascii, epsg;
    int classes_given;                /* CLI_REC_GROUND | CLI_REC_BUILDING | CLI_REC_IGNORE: set by an option */
    double unit[2];                   /* metres per unit of the input's x y and z (the run is in metres) */
    psimp_reconstruct_options o;
} cli_rec_args;
enum { CLI_REC_GROUND = 1, CLI_REC_BUILDING = 2, CLI_REC_IGNORE = 4 };

static void cli_rec_usage(FILE *f)
{
    fprintf(f,
            "usage: polysimp reconstruct IN.ply|IN.obj|IN.xyz|IN.las|IN.laz -o OUT.obj|OUT.ply|OUT.city.json [options]\n"
            "  --no-simplify         lift the kinetic partition as it is\n"
            "  --svg PREFIX          PREFIX_before.svg, PREFIX_after.svg, PREFIX_mesh.svg\n"
            "  --stats               one line of figures per stage on stdout\n"
            "  --quiet               no progress on stderr\n"
            "  --ascii               ASCII PLY output\n"
            "  --epsg N              CityJSON metadata.referenceSystem EPSG:N (e.g. 32631 for UTM 31N)\n"
            "  --footprints FILE     GeoJSON Polygon/MultiPolygon footprints in the points' coordinates:\n"
            "                        one building per feature (CityJSON id and attributes from the feature)\n"
            "  --unit-metres F       metres per unit of the input's coordinates (0.3048 for feet); default:\n"
            "                        the units its LAS coordinate system declares, else 1. Lengths of the\n"
            "                        options are metres; the mesh keeps the input's units\n"
            " classes:   --ground-classes LIST (2)  --building-classes LIST (6)  --ignore-classes LIST\n"
            "            (3,4,5,7,9,18; 'none' for an empty list)  --no-classes (ground filter, height and\n"
            "            vegetation tests instead)  --class-property NAME (PLY: integer property as classes)\n"
            "            --min-height F (m above terrain for buildings without classes, 2)\n"
            "            --vegetation-returns F (share of returns before the last of their pulse around a\n"
            "            point that makes it vegetation, 0.4)  --vegetation-planarity F (PCA planarity above\n"
            "            which a point next to an early return is vegetation, 0.15; negative: no test)\n"
            "            --vegetation-coherence F (no return numbers: share of neighbours whose normals a\n"
            "            point's agrees with below which it is scattered; a mass of scattered points over a\n"
            "            metre thick is vegetation; 0.5; negative: no test)\n"
            "            --no-roles (every point a building point, one ground plane: the paper's setting)\n"
            " lift:      --epsilon-z F (m, 0.5)  --mu F (m, smallest feature, 0.5)  --facade-floor F (0.05)\n"
            "            --snap-z F (m, 0.02)  --ground-z F (m, fixed ground height; default fitted)\n"
            "            --pairwise-cap F (m, height differences counted in eq. 15 up to this; 2 epsilon-z;\n"
            "            negative: no cap)  --no-ground  --no-bottoms  --max-cycles N (graph-cut cycles, 100)\n"
            "            --no-peaks (keep spires and conical tower roofs flat: no fan to a peak)\n");
    cli_usage_planes(f);
    cli_usage_segments(f);
    cli_usage_kinetic(f);
    cli_usage_simplify(f);
    fprintf(f, "            (reconstruct's --epsilon default: 0.6 point spacings)\n");
    cli_usage_terrain(f);
}

static int cli_rec_double(const char *o, const char *v, double *out, double lo)
{
    return cli_parse_double(o, v, out) && *out >= lo;
}

/* "2,9,26" or "none" into a class set; 0 on a bad list. */
static int cli_rec_classes(const char *o, const char *v, uint32_t set[8])
{
    psimp_class_set_clear(set);
    if (!v) return 0;
    if (!strcmp(v, "none")) return 1;
    while (*v) {
        char *end;
        long c = strtol(v, &end, 10);
        if (end == v || c < 0 || c > 255 || (*end && *end != ',')) {
            fprintf(stderr, "polysimp reconstruct: %s takes class numbers 0..255 separated by commas, or 'none'\n", o);
            return 0;
        }
        psimp_class_set_add(set, (unsigned)c);
        v = *end ? end + 1 : end;
    }
    return 1;
}

/* The classes of `set` as "2,6" ("none" when empty) into buf. */
static const char *cli_rec_list(const uint32_t set[8], char *buf, size_t cap)
{
    size_t n = 0;
    unsigned c;
    buf[0] = '\0';
    for (c = 0; c < 256 && n + 5 < cap; ++c)
        if (psimp_class_set_has(set, c)) n += (size_t)sprintf(buf + n, n ? ",%u" : "%u", c);
    if (!n) strcpy(buf, "none");
    return buf;
}

static int cli_rec_parse(int argc, char **argv, cli_rec_args *a)
{
    int i;
    memset(a, 0, sizeof(*a));
    a->o = psimp_reconstruct_options_default();
    for (i = 1; i < argc; ++i) {
        const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok = 1, used = 1;
        cli_common c = {0, 0, 0};
        int got = CLI_OPT_NONE;
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) { cli_rec_usage(stdout); exit(0); }
        if (cli_option_common(o, &c)) { a->stats |= c.stats; a->quiet |= c.quiet; a->ascii |= c.ascii; continue; }
        if (got == CLI_OPT_NONE) got = cli_option_planes(o, v, &a->o.planes);
        if (got == CLI_OPT_NONE) got = cli_option_segments(o, v, &a->o.segments);
        if (got == CLI_OPT_NONE) got = cli_option_kinetic(o, v, &a->o.kinetic);
        if (got == CLI_OPT_NONE) got = cli_option_simplify(o, v, &a->o.simplify);
        if (got == CLI_OPT_NONE) got = cli_option_lift(o, v, &a->o.lift);
        if (got == CLI_OPT_NONE) got = cli_option_terrain(o, v, &a->o.classes);
        if (got == CLI_OPT_BAD) return 0;
        if (got != CLI_OPT_NONE) { i += got == CLI_OPT_VALUE; continue; }
        if (!strcmp(o, "--no-simplify")) { a->o.no_simplify = 1; used = 0; }
        else if (!strcmp(o, "-o")) { ok = v != NULL; a->out = v; }
        else if (!strcmp(o, "--svg")) { ok = v != NULL; a->svg = v; }
        else if (!strcmp(o, "--footprints")) { ok = v != NULL; a->footprints = v; }
        else if (!strcmp(o, "--epsg")) ok = cli_parse_int(o, v, &a->epsg);
        else if (!strcmp(o, "--unit-metres")) ok = cli_parse_double(o, v, &a->o.unit_metres) && a->o.unit_metres > 0.0;
        else if (!strcmp(o, "--ground-classes")) { ok = cli_rec_classes(o, v, a->o.classes.ground_classes); a->classes_given |= CLI_REC_GROUND; }
        else if (!strcmp(o, "--building-classes")) { ok = cli_rec_classes(o, v, a->o.classes.building_classes); a->classes_given |= CLI_REC_BUILDING; }
        else if (!strcmp(o, "--ignore-classes")) { ok = cli_rec_classes(o, v, a->o.classes.ignore_classes); a->classes_given |= CLI_REC_IGNORE; }
        else if (!strcmp(o, "--no-classes")) { a->o.classes.no_classes = 1; used = 0; }
        else if (!strcmp(o, "--no-roles")) { a->o.no_roles = 1; used = 0; }
        else if (!strcmp(o, "--class-property")) { ok = v != NULL; a->class_property = v; }
        else if (!strcmp(o, "--min-height")) ok = cli_rec_double(o, v, &a->o.classes.min_height, 0);
        else if (!strcmp(o, "--vegetation-returns")) ok = cli_parse_double(o, v, &a->o.classes.vegetation_returns);
        else if (!strcmp(o, "--vegetation-planarity")) ok = cli_parse_double(o, v, &a->o.classes.vegetation_planarity);
        else if (!strcmp(o, "--vegetation-coherence")) ok = cli_parse_double(o, v, &a->o.classes.vegetation_coherence);
        else if (o[0] == '-' && o[1] != '\0') { fprintf(stderr, "polysimp reconstruct: unknown option '%s'\n", o); return 0; }
        else if (!a->in) { a->in = o; used = 0; }
        else { fprintf(stderr, "polysimp reconstruct: more than one input ('%s')\n", o); return 0; }
        if (!ok) { fprintf(stderr, "polysimp reconstruct: bad or missing value for %s\n", o); return 0; }
        i += used;
    }
    if (!a->in || !a->out) {
        fprintf(stderr, "polysimp reconstruct: need an input file and -o OUT\n");
        cli_rec_usage(stderr);
        return 0;
    }
    if (!cli_ends_with(a->out, ".obj") && !cli_ends_with(a->out, ".ply") && !cli_ends_with(a->out, ".json")) {
        fprintf(stderr, "polysimp reconstruct: output '%s' must end in .obj, .ply or .city.json\n", a->out);
        return 0;
    }
    return 1;
}

static int cli_rec_svg(const char *prefix, const char *suffix, const psimp_partition *p, const psimp_mesh *m,
                       const char *title)
{
    char path[4096];
    psimp_svg_options so = psimp_svg_options_default();
    psimp_result r;
    if (strlen(prefix) + strlen(suffix) + 1 > sizeof path) return cli_fail("svg", "prefix too long");
    strcpy(path, prefix);
    strcat(path, suffix);
    so.title = title;
    r = p ? psimp_svg_partition_save(path, p, &so) : psimp_svg_mesh_save(path, m, &so);
    if (r != PSIMP_OK) return cli_fail(path, psimp_result_string(r));
    return 0;
}

/* What the stage callback needs: the arguments, the footprints' count, when the stage now
 * reported began, and an exit status once a picture could not be written. */
typedef struct cli_rec_state {
    const cli_rec_args *a;
    const psimp_footprints *fp;
    double t;
    int failed;
} cli_rec_state;

static void cli_rec_print_classes(const cli_rec_state *S, const psimp_point_roles *roles, double ms)
{
    const psimp_class_options *c = &S->a->o.classes;
    char g[1024], b[1024], ig[1024];
    uint32_t used[8];
    int k;
    for (k = 0; k < 8; ++k) used[k] = c->ground_classes[k] & roles->classes_present[k];
    cli_rec_list(used, g, sizeof g);
    for (k = 0; k < 8; ++k) used[k] = c->building_classes[k] & roles->classes_present[k];
    cli_rec_list(used, b, sizeof b);
    for (k = 0; k < 8; ++k) used[k] = c->no_classes ? 0u : c->ignore_classes[k] & roles->classes_present[k];
    cli_rec_list(used, ig, sizeof ig);
    printf("polysimp stage=classes ground_from=%s buildings_from=%s ground_classes=%s building_classes=%s "
           "ignore_classes=%s ground=%zu building=%zu other=%zu ignored=%zu vegetation=%zu terrain_cell=%.3f "
           "terrain_rms=%.4f ms=%.3f",
           roles->ground_source == PSIMP_ROLES_CLASSES ? "classes" : "filter",
           roles->building_source == PSIMP_ROLES_CLASSES ? "classes" : "height",
           roles->ground_source == PSIMP_ROLES_CLASSES ? g : "none",
           roles->building_source == PSIMP_ROLES_CLASSES ? b : "none", ig, roles->ground, roles->building,
           roles->other, roles->ignored, roles->vegetation, roles->terrain.cell, roles->terrain.rms, ms);
    if (S->fp) printf(" footprints=%zu", S->fp->feature_count);
    if (S->a->unit[0] != 1.0 || S->a->unit[1] != 1.0)
        printf(" unit_metres=%.10g z_unit_metres=%.10g", S->a->unit[0], S->a->unit[1]);
    printf("\n");
}

/* psimp_reconstruct's stage callback: each stage's stats line (timed from the end of the one
 * before) and the partitions' pictures. Non-zero (a picture failed) cancels the run. */
static int cli_rec_stage(void *user, const psimp_reconstruct_stage *st)
{
    cli_rec_state *S = (cli_rec_state *)user;
    const cli_rec_args *a = S->a;
    const psimp_reconstruct_report *rp = st->report;
    const psimp_partition *part = st->partition;
    double ms = cli_now_ms() - S->t;
    if (!strcmp(st->name, "classes")) {
        if (a->stats) cli_rec_print_classes(S, st->roles, ms);
    } else if (!strcmp(st->name, "planes")) {
        if (a->stats)
            printf("polysimp stage=planes points=%zu planes=%zu unassigned=%zu ms=%.3f building_points=%zu rejected=%zu "
                   "absorbed=%zu\n", st->cloud->count, st->planes->plane_count, rp->unassigned_points, ms,
                   a->o.no_roles ? st->cloud->count : rp->building_points, rp->planes_rejected, rp->absorbed_points);
    } else if (!strcmp(st->name, "segments")) {
        if (a->stats) printf("polysimp stage=segments segments=%zu ms=%.3f\n", st->segments->count, ms);
    } else if (!strcmp(st->name, "kinetic")) {
        if (a->stats)
            printf("polysimp stage=kinetic segments=%zu lines=%zu vertices=%zu edges=%zu polygons=%zu ms=%.3f\n",
                   st->segments->count, part->line_count, part->vertex_count, psimp_partition_edge_count(part),
                   part->face_count, ms);
        if (a->svg && !S->failed) S->failed = cli_rec_svg(a->svg, "_before.svg", part, NULL, "kinetic partition");
    } else if (!strcmp(st->name, "simplify")) {
        if (rp->simplify_result != PSIMP_OK)
            fprintf(stderr, "polysimp: simplify: %s; lifting the partition as it is\n", psimp_result_string(rp->simplify_result));
        if (a->stats)
            printf("polysimp stage=simplify lines_in=%zu lines_out=%zu vertices_out=%zu polygons_in=%zu polygons_out=%zu "
                   "orthogonal_pairs=%zu iterations=%d ms=%.3f epsilon=%.4f\n", rp->kinetic_lines, part->line_count,
                   part->vertex_count, rp->kinetic_polygons, part->face_count, rp->orthogonal_pairs,
                   rp->simplify.iterations, ms, st->epsilon);
        if (a->svg && !S->failed)
            S->failed = cli_rec_svg(a->svg, "_after.svg", part, NULL, a->o.no_simplify ? "not simplified" : "simplified partition");
    } else if (!strcmp(st->name, "lift")) {
        const psimp_lift_report *lr = &rp->lift;
        if (a->stats)
            printf("polysimp stage=lift cells=%zu labels=%zu faces=%zu vertices=%zu ms=%.3f labels_used=%zu buildings=%zu "
                   "roof_faces=%zu wall_faces=%zu ground_faces=%zu outside_points=%zu peak_roofs=%zu\n", lr->cells,
                   lr->labels, lr->faces, lr->vertices, ms, lr->labels_used, lr->buildings, lr->roof_faces,
                   lr->wall_faces, lr->ground_faces, lr->unassigned_points, lr->peak_roofs);
        if (lr->note[0] && !a->quiet) fprintf(stderr, "polysimp: lift: %s (%zu regions)\n", lr->note, lr->fallback_regions);
    }
    if (a->stats) fflush(stdout);
    S->t = cli_now_ms(); /* the callback's own time (pictures) belongs to no stage */
    return S->failed;
}

/* psimp_reconstruct with the stats lines and pictures of its stages, then the outputs; 0 on
 * success, else the exit status. fp: footprints or NULL. */
static int cli_rec_run(cli_rec_args *a, const psimp_pointcloud *cloud, const psimp_footprints *fp, double t_start)
{
    cli_rec_state S;
    psimp_reconstruct_report rep;
    psimp_mesh mesh;
    psimp_diag diag;
    psimp_result r;
    int rc = 1;
    memset(&mesh, 0, sizeof mesh);
    memset(&diag, 0, sizeof diag);
    memset(&S, 0, sizeof S);
    S.a = a;
    S.fp = fp;
    S.t = cli_now_ms();
    a->o.footprints = fp;
    a->o.on_stage = cli_rec_stage;
    a->o.on_stage_user = &S;
    r = psimp_reconstruct(cloud, &a->o, &mesh, &rep);
    if (r != PSIMP_OK) {
        const char *what = rep.failed_stage ? rep.failed_stage : "reconstruct";
        if (S.failed) return S.failed; /* a picture failed and said so */
        if (!strcmp(what, "footprints")) what = a->footprints;
        fprintf(stderr, "polysimp: %s: %s\n", what, rep.diag.message[0] ? rep.diag.message : psimp_result_string(r));
        return 1;
    }
    if (cli_ends_with(a->out, ".json")) {
        psimp_cityjson_options co = psimp_cityjson_options_default();
        char crs[96];
        if (a->epsg > 0) {
            sprintf(crs, "https://www.opengis.net/def/crs/EPSG/0/%d", a->epsg);
            co.reference_system = crs;
        }
        if (fp) { /* building id = feature index */
            co.building_info_count = fp->feature_count;
            co.building_names = fp->ids;
            co.building_attributes = fp->properties;
        }
        r = psimp_cityjson_save(a->out, &mesh, &co);
    } else {
        r = psimp_mesh_save(a->out, &mesh, a->ascii, &diag);
    }
    if (r != PSIMP_OK) { cli_fail(a->out, psimp_result_string(r)); goto done; }
    if (a->svg && cli_rec_svg(a->svg, "_mesh.svg", NULL, &mesh, NULL)) goto done;
    if (a->stats)
        printf("polysimp stage=total faces=%zu ms=%.3f peak_kb=%ld buildings=%zu valid_solids=%zu\n", mesh.face_count,
               cli_now_ms() - t_start, cli_peak_kb(), rep.lift.buildings, rep.lift.valid_solids);
    rc = 0;
done:
    psimp_mesh_free(&mesh);
    return rc;
}

/* --class-property: the integer property read as labels becomes the classification. */
static int cli_rec_class_property(psimp_pointcloud *cloud, const char *path)
{
    size_t i;
    if (!cloud->labels) return cli_fail(path, "the class property was not read");
    if (!cloud->classification) {
        cloud->classification = (uint8_t *)malloc(cloud->count);
        if (!cloud->classification) return cli_fail(path, "out of memory");
    }
    for (i = 0; i < cloud->count; ++i) {
        int32_t c = cloud->labels[i];
        if (c < 0 || c > 255) {
            fprintf(stderr, "polysimp: %s: point %zu has class %ld, outside 0..255\n", path, i, (long)c);
            return 1;
        }
        cloud->classification[i] = (uint8_t)c;
    }
    return 0;
}

/* A class option that names no class of the file is a mistake (another survey's codes?). */
static int cli_rec_check_classes(const cli_rec_args *a, const psimp_pointcloud *cloud)
{
    static const struct { int bit; const char *name; } opts[] = {
        {CLI_REC_GROUND, "--ground-classes"}, {CLI_REC_BUILDING, "--building-classes"}, {CLI_REC_IGNORE, "--ignore-classes"}};
    const uint32_t *sets[3];
    uint32_t present[8];
    char want[1024], have[1024];
    size_t i, k;
    if (!a->classes_given || a->o.classes.no_classes) return 0;
    sets[0] = a->o.classes.ground_classes; sets[1] = a->o.classes.building_classes; sets[2] = a->o.classes.ignore_classes;
    psimp_class_set_clear(present);
    if (cloud->classification)
        for (i = 0; i < cloud->count; ++i) psimp_class_set_add(present, cloud->classification[i]);
    for (k = 0; k < 3; ++k) {
        int any = 0, named = 0, w;
        if (!(a->classes_given & opts[k].bit)) continue;
        for (w = 0; w < 8; ++w) { any |= (sets[k][w] & present[w]) != 0; named |= sets[k][w] != 0; }
        if (named && !any) {
            fprintf(stderr, "polysimp reconstruct: %s: none of the classes %s is in %s (classes present: %s)\n", opts[k].name,
                    cli_rec_list(sets[k], want, sizeof want), a->in,
                    cloud->classification ? cli_rec_list(present, have, sizeof have) : "none, the file has no classification");
            return 1;
        }
    }
    return 0;
}

int psimp_cli_reconstruct(int argc, char **argv)
{
    cli_rec_args a;
    psimp_pointcloud cloud;
    psimp_read_options ro;
    psimp_footprints fp;
    psimp_diag diag;
    psimp_result r;
    double t0 = cli_now_ms();
    int rc;
    if (!cli_rec_parse(argc, argv, &a)) return 1;
    a.o.planes.progress = a.o.segments.progress = a.o.kinetic.progress = cli_progress;
    a.o.simplify.progress = a.o.lift.progress = cli_progress;
    a.o.planes.progress_user = a.o.segments.progress_user = a.o.kinetic.progress_user = &a.quiet;
    a.o.simplify.progress_user = a.o.lift.progress_user = &a.quiet;
    memset(&diag, 0, sizeof diag);
    memset(&cloud, 0, sizeof cloud);
    ro = psimp_read_options_default();
    ro.label_property = a.class_property;
    if ((r = psimp_pointcloud_load(a.in, &ro, &cloud, &diag)) != PSIMP_OK) {
        if (diag.message[0]) fprintf(stderr, "polysimp: %s: %s\n", a.in, diag.message);
        return cli_fail(a.in, psimp_result_string(r));
    }
    if (cloud.count == 0) { psimp_pointcloud_free(&cloud); return cli_fail(a.in, "no points"); }
    if (a.class_property && (rc = cli_rec_class_property(&cloud, a.in)) != 0) { psimp_pointcloud_free(&cloud); return rc; }
    if ((rc = cli_rec_check_classes(&a, &cloud)) != 0) { psimp_pointcloud_free(&cloud); return rc; }
    psimp_pointcloud_units(&cloud, a.o.unit_metres, a.unit); /* for the stats: psimp_reconstruct runs in metres */
    memset(&fp, 0, sizeof fp);
    if (a.footprints) {
        if (a.o.no_roles) { psimp_pointcloud_free(&cloud); return cli_fail("--footprints", "needs the point roles (not --no-roles)"); }
        if ((r = psimp_footprints_load(a.footprints, NULL, &fp, &diag)) != PSIMP_OK) {
            fprintf(stderr, "polysimp: %s: %s%s%s\n", a.footprints, psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
            psimp_pointcloud_free(&cloud);
            return 1;
        }
    }
    rc = cli_rec_run(&a, &cloud, a.footprints ? &fp : NULL, t0);
    psimp_footprints_free(&fp);
    psimp_pointcloud_free(&cloud);
    return rc;
}
