/* polysimp tile / reconstruct-tiles: a city in tiles, reconstructed in parallel processes.
 *
 *   polysimp tile IN... -o DIR [--size M] [--overlap M] [--origin X,Y] [--quiet]
 *   polysimp reconstruct-tiles DIR -o OUT.city.jsonl [-j N] [--no-simplify] [--no-classes]
 *            [--min-points N] [--epsg N] [--footprints FILE.geojson] [--allow-cut] [--stats] [--quiet]
 *
 * `tile` reads every input whole (any format of psimp_pointcloud_load; memory about 40 bytes a
 * point in all) and writes DIR/tile_<I>_<J>.las (LAS 1.2, point format 1: classification and
 * returns kept; classes above 31 and return numbers above 7 do not fit the format and are
 * clipped, with a warning) for every tile of the grid whose core plus overlap holds a point,
 * and DIR/index.txt:
 *   polysimp-tiles 1
 *   origin X Y            the grid: tile (I, J) has the core [X + I size, X + (I+1) size) x ...
 *   size S
 *   overlap O             metres of points around each core in its file
 *   translate X Y Z       whole metres: the LAS offset of every tile and the CityJSON translate
 *   scale F               the LAS scale of every tile (0.001)
 *   cells G T             the ground filter's and the terrain's cells for every tile, from the
 *                         whole input's point spacing (optional; reconstruct-tiles uses them
 *                         unless given others)
 *   tiles N
 *   FILE X0 Y0 X1 Y1 POINTS   N lines: file name (in DIR), core rectangle, points in the file
 * Numbers are written with %.17g. One scale and offset for all tiles: a point has the same
 * coordinate bits in every tile that holds it, and one set of cells (each tile would derive its
 * own from its points' spacing where the data are sparse): the tile-independence of >>tiles
 * needs both.
 *
 * `reconstruct-tiles` runs psimp_tile_reconstruct on every tile of DIR/index.txt, N processes at
 * a time (fork), each writing OUT.part<K> (its feature lines in id order); then merges them in id
 * order after the CityJSONSeq header line into OUT, and removes the parts. A failed tile (error,
 * signal) is named on stderr and the command fails (no OUT). Buildings cut by a tile's overlap
 * margin (the overlap was too small for them: their models may lack points, and the tiles on
 * both sides may each write a piece) fail the command too, naming the tiles and the first
 * building of each; with --allow-cut they are warnings, and of two pieces with one id the
 * first tile's (index order) is kept, the others counted in a warning. --stats prints
 *   polysimp stage=tiles tiles=N buildings=N ms=F points=N cut=N worker_peak_kb=K worker_cpu_s=F
 * (points: in the tile files, overlaps counted again; worker_cpu_s: user + system time of all
 * the workers). */
#define _POSIX_C_SOURCE 200809L /* fork, waitpid, getline */
#include "polysimp_cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <errno.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <sys/stat.h>
#include <sys/resource.h>
#include <unistd.h>

#define CLI_TILES_SCALE 0.001 /* LAS millimetres, as the generator and most surveys */


static void cli_tile_usage(FILE *f)
{
    fprintf(f,
            "usage: polysimp tile IN... -o DIR [options]\n"
            "  --size M          metres: side of a tile's core (250)\n"
            "  --overlap M       metres of points around each core (57: half the largest building of\n"
            "                    100 m, the crop's 5 m pad and two 1 m cells)\n"
            "  --origin X,Y      the grid's origin (default: the floor of the data's minimum)\n"
            "  --quiet           no warnings or progress on stderr\n"
            "Writes DIR/tile_I_J.las and DIR/index.txt (see examples/polysimp_tiles.c).\n");
}

static void cli_rtiles_usage(FILE *f)
{
    fprintf(f,
            "usage: polysimp reconstruct-tiles DIR -o OUT.city.jsonl [options]\n"
            "  -j N              tiles reconstructed at a time, each in its own process (1)\n"
            "  --no-simplify     lift the kinetic partitions as they are\n"
            "  --no-classes      building points from the ground filter and height tests, not classes\n"
            "  --min-points N    buildings of fewer building points are skipped (20)\n"
            "  --epsg N          CityJSON metadata.referenceSystem EPSG:N\n"
            "  --allow-cut       buildings cut by the overlap margin are warnings, not an error\n"
            "  --footprints FILE GeoJSON footprints: one building per feature, named by its id\n"
            "  --ground-cell F, --slope F, --max-window F, --terrain-cell F: as for reconstruct (the\n"
            "                    cells default to the index's, from the whole input's point spacing)\n"
            "  --stats           'polysimp stage=tiles tiles=N buildings=N ms=F ...' on stdout\n"
            "  --quiet           no warnings or progress on stderr\n"
            "Writes CityJSON Text Sequences: a CityJSON header line, then one CityJSONFeature a building,\n"
            "sorted by id; the same bytes for every -j.\n");
}

/* ---- LAS 1.2 point format 1 writer ---- */
static void put16(unsigned char *p, unsigned v) { p[0] = (unsigned char)(v & 255u); p[1] = (unsigned char)((v >> 8) & 255u); }
static void put32(unsigned char *p, unsigned long v)
{
    int k;
    for (k = 0; k < 4; ++k) p[k] = (unsigned char)((v >> (8 * k)) & 255u);
}
static void putf64(unsigned char *p, double v)
{
    unsigned char b[8];
    int k, one = 1;
    memcpy(b, &v, 8);
    if (*(unsigned char *)&one) memcpy(p, b, 8);
    else for (k = 0; k < 8; ++k) p[k] = b[7 - k];
}
/* The LAS integer of coordinate v: round((v - off) / scale); 0 when it does not fit int32. */
static int las_int(double v, double off, long *out)
{
    double q = floor((v - off) / CLI_TILES_SCALE + 0.5);
    if (!(q >= -2147483647.0 && q <= 2147483647.0)) return 0;
    *out = (long)q;
    return 1;
}

typedef struct tile_src { /* the points of one tile: (input, point) pairs */
    size_t n, cap;
    uint32_t *in;
    size_t *pt;
} tile_src;

/* Writes the points `t` of clouds `c` to `path`. Returns 0; -1: the file cannot be written, -2: a
 * coordinate does not fit LAS's 32-bit integers, -3: more than 2^32 points. */
static int write_tile_las(const char *path, const psimp_pointcloud *c, const tile_src *t, const double off[3],
                          size_t *clipped)
{
    unsigned char h[227], rec[28];
    double mn[3], mx[3];
    unsigned long by_return[5] = {0, 0, 0, 0, 0};
    size_t i;
    int k;
    FILE *f;
    if (t->n > 0xFFFFFFFFul) return -3;
    for (k = 0; k < 3; ++k) { mn[k] = HUGE_VAL; mx[k] = -HUGE_VAL; }
    for (i = 0; i < t->n; ++i) {
        const psimp_pointcloud *p = &c[t->in[i]];
        size_t j = t->pt[i];
        for (k = 0; k < 3; ++k) {
            double v = p->xyz[3 * j + (size_t)k];
            long q;
            if (!las_int(v, off[k], &q)) return -2;
            v = off[k] + CLI_TILES_SCALE * (double)q;
            if (v < mn[k]) mn[k] = v;
            if (v > mx[k]) mx[k] = v;
        }
        if (p->returns) {
            int rn = p->returns[j] & 15;
            if (rn >= 1 && rn <= 5) by_return[rn - 1]++;
        }
    }
    memset(h, 0, sizeof h);
    memcpy(h, "LASF", 4);
    h[24] = 1; h[25] = 2;
    memcpy(h + 26, "polysimp tile", 13);
    memcpy(h + 58, "polysimp", 8);
    put16(h + 94, 227);
    put32(h + 96, 227);
    h[104] = 1;
    put16(h + 105, 28);
    put32(h + 107, (unsigned long)t->n);
    for (k = 0; k < 5; ++k) put32(h + 111 + 4 * k, by_return[k]);
    for (k = 0; k < 3; ++k) { putf64(h + 131 + 8 * k, CLI_TILES_SCALE); putf64(h + 155 + 8 * k, off[k]); }
    for (k = 0; k < 3; ++k) { putf64(h + 179 + 16 * k, mx[k]); putf64(h + 187 + 16 * k, mn[k]); }
    f = fopen(path, "wb");
    if (!f) return -1;
    if (fwrite(h, 1, sizeof h, f) != sizeof h) { fclose(f); return -1; }
    for (i = 0; i < t->n; ++i) {
        const psimp_pointcloud *p = &c[t->in[i]];
        size_t j = t->pt[i];
        int rn = p->returns ? p->returns[j] & 15 : 0, nr = p->returns ? p->returns[j] >> 4 : 0;
        int cls = p->classification ? p->classification[j] : 0;
        memset(rec, 0, sizeof rec);
        for (k = 0; k < 3; ++k) {
            long q = 0;
            (void)las_int(p->xyz[3 * j + (size_t)k], off[k], &q);
            put32(rec + 4 * k, (unsigned long)q & 0xFFFFFFFFul);
        }
        if (rn > 7 || nr > 7 || cls > 31) (*clipped)++;
        rec[14] = (unsigned char)((rn > 7 ? 7 : rn) | ((nr > 7 ? 7 : nr) << 3));
        rec[15] = (unsigned char)(cls > 31 ? 31 : cls);
        if (fwrite(rec, 1, sizeof rec, f) != sizeof rec) { fclose(f); return -1; }
    }
    return fclose(f) == 0 ? 0 : -1;
}

static int tile_src_push(tile_src *t, uint32_t in, size_t pt)
{
    if (t->n == t->cap) {
        size_t cap = t->cap ? 2 * t->cap : 1024;
        uint32_t *a = (uint32_t *)realloc(t->in, cap * sizeof *a);
        size_t *b;
        if (!a) return 0;
        t->in = a;
        b = (size_t *)realloc(t->pt, cap * sizeof *b);
        if (!b) return 0;
        t->pt = b;
        t->cap = cap;
    }
    t->in[t->n] = in;
    t->pt[t->n++] = pt;
    return 1;
}

int psimp_cli_tile(int argc, char **argv)
{
    const char *dir = NULL;
    const char **in = NULL;
    int nin = 0, quiet = 0, have_origin = 0, i, rc = 1;
    double size = 250.0, overlap = psimp_tile_overlap(NULL), origin[2] = {0.0, 0.0};
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL}, off[3];
    psimp_pointcloud *clouds = NULL;
    long ix0, ix1, iy0, iy1, ix, iy;
    size_t written = 0, total = 0, clipped = 0, ntiles;
    char path[4096], msg[4600];
    FILE *idx = NULL;
    tile_src t;
    memset(&t, 0, sizeof t);
    in = (const char **)calloc((size_t)argc + 1, sizeof *in);
    if (!in) return cli_fail("tile", "out of memory");
    for (i = 1; i < argc; ++i) {
        const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) { cli_tile_usage(stdout); free(in); return 0; }
        if (!strcmp(o, "-o")) { if (!v) { free(in); return cli_fail("tile", "-o needs a directory"); } dir = v; ++i; continue; }
        if (!strcmp(o, "--quiet")) { quiet = 1; continue; }
        if (!strcmp(o, "--size") || !strcmp(o, "--overlap")) {
            double d;
            if (!cli_parse_double(o, v, &d)) { free(in); return 1; }
            if (!strcmp(o, "--size") ? !(d > 0.0) : !(d >= 0.0)) {
                fprintf(stderr, "polysimp tile: %s must be %s\n", o, !strcmp(o, "--size") ? "positive" : "non-negative");
                free(in);
                return 1;
            }
            if (!strcmp(o, "--size")) size = d; else overlap = d;
            ++i;
            continue;
        }
        if (!strcmp(o, "--origin")) {
            char *e1, *e2;
            if (!v) { free(in); return cli_fail("tile", "--origin needs X,Y"); }
            origin[0] = strtod(v, &e1);
            if (e1 == v || *e1 != ',' || (origin[1] = strtod(e1 + 1, &e2), e2 == e1 + 1 || *e2) ||
                !(origin[0] - origin[0] == 0.0) || !(origin[1] - origin[1] == 0.0)) {
                free(in);
                return cli_fail("tile", "--origin: expected two finite numbers X,Y");
            }
            have_origin = 1;
            ++i;
            continue;
        }
        if (o[0] == '-' && o[1] != '\0') { fprintf(stderr, "polysimp tile: unknown option '%s'\n", o); cli_tile_usage(stderr); free(in); return 1; }
        in[nin++] = o;
    }
    if (!nin || !dir) { fprintf(stderr, "polysimp tile: need input files and -o DIR\n"); cli_tile_usage(stderr); free(in); return 1; }
    clouds = (psimp_pointcloud *)calloc((size_t)nin, sizeof *clouds);
    if (!clouds) { free(in); return cli_fail("tile", "out of memory"); }
    for (i = 0; i < nin; ++i) {
        psimp_diag diag;
        psimp_result r;
        size_t j;
        memset(&diag, 0, sizeof diag);
        r = psimp_pointcloud_load(in[i], NULL, &clouds[i], &diag);
        if (r != PSIMP_OK) {
            snprintf(msg, sizeof msg, "%s: %s%s%s", in[i], psimp_result_string(r), diag.message[0] ? ": " : "", diag.message);
            cli_fail("tile", msg);
            goto done;
        }
        if (diag.skipped && !quiet) fprintf(stderr, "polysimp tile: %s: %zu points skipped (%s)\n", in[i], diag.skipped, diag.message);
        for (j = 0; j < clouds[i].count; ++j) {
            int k;
            for (k = 0; k < 3; ++k) {
                double v = clouds[i].xyz[3 * j + (size_t)k];
                if (v < lo[k]) lo[k] = v;
                if (v > hi[k]) hi[k] = v;
            }
        }
        total += clouds[i].count;
    }
    if (total == 0) { cli_fail("tile", "the inputs hold no point"); goto done; }
    if (total > 0xFFFFFFFFul) { cli_fail("tile", "more than 2^32 points"); goto done; }
    for (i = 0; i < 3; ++i) off[i] = floor(lo[i]);
    if (!have_origin) { origin[0] = off[0]; origin[1] = off[1]; }
    ix0 = (long)floor((lo[0] - origin[0]) / size); ix1 = (long)floor((hi[0] - origin[0]) / size);
    iy0 = (long)floor((lo[1] - origin[1]) / size); iy1 = (long)floor((hi[1] - origin[1]) / size);
    ntiles = (size_t)(ix1 - ix0 + 1) * (size_t)(iy1 - iy0 + 1);
    if (ntiles > 1000000) { cli_fail("tile", "more than a million tiles: --size is too small"); goto done; }
    if (mkdir(dir, 0777) != 0 && errno != EEXIST) {
        snprintf(msg, sizeof msg, "%s: cannot create the directory: %s", dir, strerror(errno));
        cli_fail("tile", msg);
        goto done;
    }
    snprintf(path, sizeof path, "%s/index.txt", dir);
    idx = fopen(path, "w");
    if (!idx) { snprintf(msg, sizeof msg, "%s: cannot write", path); cli_fail("tile", msg); goto done; }
    fprintf(idx, "polysimp-tiles 1\norigin %.17g %.17g\nsize %.17g\noverlap %.17g\ntranslate %.17g %.17g %.17g\n"
                 "scale %.17g\n", origin[0], origin[1], size, overlap, off[0], off[1], off[2], CLI_TILES_SCALE);
    { /* the cells every tile derives from the whole input (psimp_point_spacing) */
        double sp;
        if (psimp_point_spacing(clouds, (size_t)nin, NULL, &sp) != PSIMP_OK) { cli_fail("tile", "cannot measure the point spacing"); goto done; }
        fprintf(idx, "cells %.17g %.17g\n", sp > 1.0 ? sp : 1.0, 2.0 * sp > 1.0 ? 2.0 * sp : 1.0);
    }
    /* the tiles with a point, counted first so that the count line comes before them */
    {
        size_t count = 0, done_tiles = 0;
        long pass;
        for (pass = 0; pass < 2; ++pass) {
            if (pass == 1) fprintf(idx, "tiles %zu\n", count);
            for (iy = iy0; iy <= iy1; ++iy)
                for (ix = ix0; ix <= ix1; ++ix) {
                    double x0 = origin[0] + (double)ix * size, x1 = origin[0] + (double)(ix + 1) * size;
                    double y0 = origin[1] + (double)iy * size, y1 = origin[1] + (double)(iy + 1) * size;
                    double ex0 = x0 - overlap, ex1 = x1 + overlap, ey0 = y0 - overlap, ey1 = y1 + overlap;
                    int c;
                    t.n = 0;
                    for (c = 0; c < nin; ++c) {
                        size_t j;
                        for (j = 0; j < clouds[c].count; ++j) {
                            double x = clouds[c].xyz[3 * j], y = clouds[c].xyz[3 * j + 1];
                            if (x < ex0 || x >= ex1 || y < ey0 || y >= ey1) continue;
                            if (pass == 0) { t.n++; break; }
                            if (!tile_src_push(&t, (uint32_t)c, j)) { cli_fail("tile", "out of memory"); goto done; }
                        }
                        if (pass == 0 && t.n) break;
                    }
                    if (!t.n) continue;
                    if (pass == 0) { count++; continue; }
                    snprintf(path, sizeof path, "%s/tile_%ld_%ld.las", dir, ix, iy);
                    {
                        int w = write_tile_las(path, clouds, &t, off, &clipped);
                        if (w != 0) {
                            snprintf(msg, sizeof msg, "%s: %s", path,
                                     w == -2 ? "a coordinate is too far from the offset for LAS"
                                     : w == -3 ? "more than 2^32 points in one tile (a smaller --size)" : "cannot write");
                            cli_fail("tile", msg);
                            goto done;
                        }
                    }
                    fprintf(idx, "tile_%ld_%ld.las %.17g %.17g %.17g %.17g %zu\n", ix, iy, x0, y0, x1, y1, t.n);
                    written += t.n;
                    done_tiles++;
                    cli_progress(&quiet, "tile", (double)done_tiles / (double)count);
                }
        }
    }
    if (fclose(idx) != 0) { idx = NULL; cli_fail("tile", "cannot write index.txt"); goto done; }
    idx = NULL;
    if (clipped && !quiet)
        fprintf(stderr, "polysimp tile: %zu points had a class above 31 or a return number above 7: clipped (LAS format 1)\n", clipped);
    rc = 0;
done:
    if (idx) fclose(idx);
    for (i = 0; i < nin; ++i) psimp_pointcloud_free(&clouds[i]);
    free(clouds);
    free(in);
    free(t.in);
    free(t.pt);
    (void)written;
    return rc;
}

/* ---- reconstruct-tiles ---- */
typedef struct tile_entry {
    char file[256];
    double x0, y0, x1, y1;
    size_t points;
} tile_entry;

typedef struct tile_index {
    double origin[2], size, overlap, translate[3], scale;
    double cells[2];       /* ground filter, terrain; 0 0 without a cells line */
    size_t count;
    tile_entry *tiles;
} tile_index;

/* Reads DIR/index.txt strictly; on error writes the reason (with the line) to msg. */
static int read_index(const char *dir, tile_index *ix, char *msg, size_t cap)
{
    char path[4096], line[1024];
    FILE *f;
    size_t lineno = 0, k;
    memset(ix, 0, sizeof *ix);
    snprintf(path, sizeof path, "%s/index.txt", dir);
    f = fopen(path, "r");
    if (!f) { snprintf(msg, cap, "%s: cannot open", path); return 0; }
#define IDX_LINE() (lineno++, fgets(line, sizeof line, f) != NULL)
#define IDX_BAD(what) do { snprintf(msg, cap, "%s: line %zu: %s", path, lineno, what); fclose(f); free(ix->tiles); ix->tiles = NULL; return 0; } while (0)
    if (!IDX_LINE() || strcmp(line, "polysimp-tiles 1\n") != 0) IDX_BAD("expected 'polysimp-tiles 1'");
    if (!IDX_LINE() || sscanf(line, "origin %lf %lf", &ix->origin[0], &ix->origin[1]) != 2) IDX_BAD("expected 'origin X Y'");
    if (!IDX_LINE() || sscanf(line, "size %lf", &ix->size) != 1 || !(ix->size > 0.0)) IDX_BAD("expected 'size S' with S > 0");
    if (!IDX_LINE() || sscanf(line, "overlap %lf", &ix->overlap) != 1 || !(ix->overlap >= 0.0)) IDX_BAD("expected 'overlap O' with O >= 0");
    if (!IDX_LINE() || sscanf(line, "translate %lf %lf %lf", &ix->translate[0], &ix->translate[1], &ix->translate[2]) != 3)
        IDX_BAD("expected 'translate X Y Z'");
    if (!IDX_LINE() || sscanf(line, "scale %lf", &ix->scale) != 1 || !(ix->scale > 0.0)) IDX_BAD("expected 'scale F' with F > 0");
    if (!IDX_LINE()) IDX_BAD("expected 'tiles N'");
    if (!strncmp(line, "cells ", 6)) {
        if (sscanf(line, "cells %lf %lf", &ix->cells[0], &ix->cells[1]) != 2 || !(ix->cells[0] > 0.0 && ix->cells[0] < 1e9) ||
            !(ix->cells[1] > 0.0 && ix->cells[1] < 1e9))
            IDX_BAD("expected 'cells G T' with 0 < G, T < 1e9");
        if (!IDX_LINE()) IDX_BAD("expected 'tiles N'");
    }
    if (sscanf(line, "tiles %zu", &ix->count) != 1 || ix->count == 0 || ix->count > 10000000)
        IDX_BAD("expected 'tiles N' with 0 < N <= 10^7");
    ix->tiles = (tile_entry *)calloc(ix->count, sizeof *ix->tiles);
    if (!ix->tiles) IDX_BAD("out of memory");
    for (k = 0; k < ix->count; ++k) {
        tile_entry *t = &ix->tiles[k];
        char extra[2];
        if (!IDX_LINE()) IDX_BAD("fewer tile lines than 'tiles N' says");
        if (sscanf(line, "%255s %lf %lf %lf %lf %zu %1s", t->file, &t->x0, &t->y0, &t->x1, &t->y1, &t->points, extra) != 6)
            IDX_BAD("expected 'FILE X0 Y0 X1 Y1 POINTS'");
        if (!(t->x0 < t->x1) || !(t->y0 < t->y1) || strchr(t->file, '/')) IDX_BAD("empty core rectangle or a '/' in the file name");
    }
    if (IDX_LINE()) IDX_BAD("more lines than 'tiles N' says");
#undef IDX_LINE
#undef IDX_BAD
    fclose(f);
    return 1;
}

typedef struct rtiles_args {
    const char *dir, *out;
    int jobs, stats, quiet, no_simplify, no_classes, epsg, allow_cut;
    int min_points;
    const char *footprints;
    psimp_footprints fp; /* read once, before the workers start */
    psimp_class_options classes; /* --ground-cell, --slope, --max-window, --terrain-cell */
} rtiles_args;

static int file_write(void *user, const void *data, size_t size)
{
    return fwrite(data, 1, size, (FILE *)user) == size ? 0 : 1;
}

static void tile_options(const rtiles_args *a, const tile_index *ix, psimp_tile_options *o, char *epsg_buf)
{
    *o = psimp_tile_options_default();
    o->overlap = ix->overlap;
    o->size = ix->size;
    o->translate[0] = ix->translate[0];
    o->translate[1] = ix->translate[1];
    o->translate[2] = ix->translate[2];
    o->min_points = (size_t)a->min_points;
    o->reconstruct.no_simplify = a->no_simplify;
    o->reconstruct.classes.no_classes = a->no_classes;
    o->reconstruct.classes.ground.cell = a->classes.ground.cell > 0.0 ? a->classes.ground.cell : ix->cells[0];
    o->reconstruct.classes.ground.slope = a->classes.ground.slope;
    o->reconstruct.classes.ground.max_window = a->classes.ground.max_window;
    o->reconstruct.classes.terrain_cell = a->classes.terrain_cell > 0.0 ? a->classes.terrain_cell : ix->cells[1];
    if (a->footprints) o->reconstruct.footprints = &a->fp;
    if (a->epsg > 0) {
        sprintf(epsg_buf, "https://www.opengis.net/def/crs/EPSG/0/%d", a->epsg);
        o->cityjson.reference_system = epsg_buf;
    }
}

/* The worker: one tile to OUT.part<k> and OUT.part<k>.stat; the process exit status. */
static int run_tile(const rtiles_args *a, const tile_index *ix, size_t k)
{
    const tile_entry *t = &ix->tiles[k];
    char path[4600], part[4200], epsg[96];
    psimp_pointcloud cloud;
    psimp_tile_options o;
    psimp_tile_report rep;
    psimp_diag diag;
    psimp_result r;
    FILE *f;
    double t0 = cli_now_ms();
    snprintf(path, sizeof path, "%s/%s", a->dir, t->file);
    memset(&diag, 0, sizeof diag);
    r = psimp_pointcloud_load(path, NULL, &cloud, &diag);
    if (r != PSIMP_OK) {
        fprintf(stderr, "polysimp: reconstruct-tiles: tile %s: %s%s%s\n", t->file, psimp_result_string(r),
                diag.message[0] ? ": " : "", diag.message);
        return 1;
    }
    tile_options(a, ix, &o, epsg);
    snprintf(part, sizeof part, "%s.part%zu", a->out, k);
    f = fopen(part, "wb");
    if (!f) { fprintf(stderr, "polysimp: reconstruct-tiles: %s: cannot write\n", part); psimp_pointcloud_free(&cloud); return 1; }
    r = psimp_tile_reconstruct(&cloud, t->x0, t->y0, t->x1, t->y1, &o, file_write, f, &rep);
    psimp_pointcloud_free(&cloud);
    if (fclose(f) != 0 && r == PSIMP_OK) r = PSIMP_ERR_IO;
    if (r != PSIMP_OK) {
        fprintf(stderr, "polysimp: reconstruct-tiles: tile %s: %s%s%s%s%s\n", t->file, psimp_result_string(r),
                rep.failed_stage ? " in " : "", rep.failed_stage ? rep.failed_stage : "", rep.diag.message[0] ? ": " : "",
                rep.diag.message);
        return 1;
    }
    if (rep.cut && (!a->quiet || !a->allow_cut))
        fprintf(stderr, "polysimp: reconstruct-tiles: %stile %s: %zu building(s) cut by the overlap margin (first %s): "
                        "their models may lack points; tile again with a larger --overlap\n",
                a->allow_cut ? "warning: " : "", t->file, rep.cut, rep.diag.message);
    snprintf(part, sizeof part, "%s.part%zu.stat", a->out, k);
    f = fopen(part, "w");
    if (!f) return 1;
    fprintf(f, "%zu %zu %zu %ld %.3f\n", rep.features, rep.points, rep.cut, cli_peak_kb(), cli_now_ms() - t0);
    return fclose(f) == 0 ? 0 : 1;
}

/* A line read whole (getline), with the id it starts with. */
typedef struct part_reader {
    FILE *f;
    char *line;
    size_t cap;
    ssize_t len;
    const char *id;   /* into line */
    size_t id_len;
} part_reader;

static int part_next(part_reader *p)
{
    static const char head[] = "{\"type\":\"CityJSONFeature\",\"id\":\"";
    const char *e;
    p->len = getline(&p->line, &p->cap, p->f);
    if (p->len < 0) { p->id = NULL; return 0; }
    if (strncmp(p->line, head, sizeof head - 1) != 0 || p->line[p->len - 1] != '\n') return -1;
    for (e = p->line + sizeof head - 1; *e && *e != '"'; ++e) /* the closing quote: escapes skipped */
        if (*e == '\\' && e[1]) ++e;
    if (*e != '"') return -1;
    p->id = p->line + sizeof head - 1;
    p->id_len = (size_t)(e - p->id);
    return 1;
}
static int id_cmp(const part_reader *a, const part_reader *b)
{
    size_t n = a->id_len < b->id_len ? a->id_len : b->id_len;
    int c = memcmp(a->id, b->id, n);
    return c ? c : (a->id_len < b->id_len ? -1 : a->id_len > b->id_len ? 1 : 0);
}

static void remove_parts(const rtiles_args *a, size_t n)
{
    char part[4200];
    size_t k;
    for (k = 0; k < n; ++k) {
        snprintf(part, sizeof part, "%s.part%zu", a->out, k);
        remove(part);
        snprintf(part, sizeof part, "%s.part%zu.stat", a->out, k);
        remove(part);
    }
}

/* Merges the parts in id order after the header into OUT; counts the features. */
static int merge_parts(const rtiles_args *a, const tile_index *ix, size_t *features, size_t *dropped)
{
    part_reader *p = (part_reader *)calloc(ix->count, sizeof *p);
    psimp_tile_options o;
    char part[4200], epsg[96], msg[4400];
    FILE *out = NULL;
    size_t k, live = 0;
    int ok = 0;
    part_reader last;
    char *last_id = NULL;
    size_t last_cap = 0;
    *features = 0;
    *dropped = 0;
    memset(&last, 0, sizeof last);
    if (!p) return cli_fail("reconstruct-tiles", "out of memory"), 0;
    for (k = 0; k < ix->count; ++k) {
        int r;
        snprintf(part, sizeof part, "%s.part%zu", a->out, k);
        p[k].f = fopen(part, "rb");
        if (!p[k].f) {
            snprintf(msg, sizeof msg, "%s: cannot open (%s; too many tiles open at once?)", part, strerror(errno));
            cli_fail("reconstruct-tiles", msg);
            goto done;
        }
        r = part_next(&p[k]);
        if (r < 0) { snprintf(msg, sizeof msg, "tile %s: a malformed feature line", ix->tiles[k].file); cli_fail("reconstruct-tiles", msg); goto done; }
        live += (size_t)r;
    }
    out = fopen(a->out, "wb");
    if (!out) { snprintf(msg, sizeof msg, "%s: cannot write", a->out); cli_fail("reconstruct-tiles", msg); goto done; }
    tile_options(a, ix, &o, epsg);
    if (psimp_cityjsonseq_header_write(&o, file_write, out) != PSIMP_OK) { cli_fail("reconstruct-tiles", "cannot write the header"); goto done; }
    while (live) {
        size_t best = ix->count;
        int r;
        for (k = 0; k < ix->count; ++k)
            if (p[k].id && (best == ix->count || id_cmp(&p[k], &p[best]) < 0)) best = k;
        if (last_id && last.id_len == p[best].id_len && memcmp(last_id, p[best].id, last.id_len) == 0) {
            if (!a->allow_cut) {
                snprintf(msg, sizeof msg, "building %.*s written by two tiles (the second %s)", (int)p[best].id_len,
                         p[best].id, ix->tiles[best].file);
                cli_fail("reconstruct-tiles", msg);
                goto done;
            }
            (*dropped)++; /* a second piece of a cut building: the first tile's is kept */
            r = part_next(&p[best]);
            if (r < 0) { snprintf(msg, sizeof msg, "tile %s: a malformed feature line", ix->tiles[best].file); cli_fail("reconstruct-tiles", msg); goto done; }
            if (r == 0) live--;
            continue;
        }
        if (p[best].id_len + 1 > last_cap) {
            char *t = (char *)realloc(last_id, p[best].id_len + 1);
            if (!t) { cli_fail("reconstruct-tiles", "out of memory"); goto done; }
            last_id = t;
            last_cap = p[best].id_len + 1;
        }
        memcpy(last_id, p[best].id, p[best].id_len);
        last.id = last_id;
        last.id_len = p[best].id_len;
        if (fwrite(p[best].line, 1, (size_t)p[best].len, out) != (size_t)p[best].len) { cli_fail("reconstruct-tiles", "cannot write the output"); goto done; }
        (*features)++;
        r = part_next(&p[best]);
        if (r < 0) { snprintf(msg, sizeof msg, "tile %s: a malformed feature line", ix->tiles[best].file); cli_fail("reconstruct-tiles", msg); goto done; }
        if (r > 0 && id_cmp(&last, &p[best]) >= 0) {
            snprintf(msg, sizeof msg, "tile %s: feature lines out of id order", ix->tiles[best].file);
            cli_fail("reconstruct-tiles", msg);
            goto done;
        }
        if (r == 0) live--;
    }
    ok = 1;
done:
    if (out && fclose(out) != 0 && ok) { cli_fail("reconstruct-tiles", "cannot write the output"); ok = 0; }
    if (!ok) remove(a->out);
    for (k = 0; k < ix->count; ++k) { if (p[k].f) fclose(p[k].f); free(p[k].line); }
    free(p);
    free(last_id);
    return ok;
}

int psimp_cli_reconstruct_tiles(int argc, char **argv)
{
    rtiles_args a;
    tile_index ix;
    pid_t *pids = NULL;
    size_t next = 0, running = 0, finished = 0, failed = 0, k, features = 0, points = 0, cut = 0, dropped = 0;
    long worker_peak = 0;
    double t0;
    char msg[4600];
    int i;
    memset(&a, 0, sizeof a);
    a.jobs = 1;
    a.classes = psimp_class_options_default();
    for (i = 1; i < argc; ++i) {
        const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int got = cli_option_terrain(o, v, &a.classes);
        if (got == CLI_OPT_BAD) return 1;
        if (got != CLI_OPT_NONE) { i += got == CLI_OPT_VALUE; continue; }
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) { cli_rtiles_usage(stdout); return 0; }
        if (!strcmp(o, "-o")) { if (!v) return cli_fail("reconstruct-tiles", "-o needs a file name"); a.out = v; ++i; continue; }
        if (!strcmp(o, "--stats")) { a.stats = 1; continue; }
        if (!strcmp(o, "--quiet")) { a.quiet = 1; continue; }
        if (!strcmp(o, "--no-simplify")) { a.no_simplify = 1; continue; }
        if (!strcmp(o, "--no-classes")) { a.no_classes = 1; continue; }
        if (!strcmp(o, "--allow-cut")) { a.allow_cut = 1; continue; }
        if (!strcmp(o, "--footprints")) {
            if (!v) return cli_fail("reconstruct-tiles", "--footprints needs a file name");
            a.footprints = v;
            ++i;
            continue;
        }
        if (!strcmp(o, "-j") || !strcmp(o, "--min-points") || !strcmp(o, "--epsg")) {
            int n;
            if (!cli_parse_int(o, v, &n)) return 1;
            if (!strcmp(o, "-j")) {
                if (n < 1 || n > 4096) return cli_fail("reconstruct-tiles", "-j must be between 1 and 4096");
                a.jobs = n;
            } else if (!strcmp(o, "--min-points")) a.min_points = n;
            else a.epsg = n;
            ++i;
            continue;
        }
        if (o[0] == '-' && o[1] != '\0') { fprintf(stderr, "polysimp reconstruct-tiles: unknown option '%s'\n", o); cli_rtiles_usage(stderr); return 1; }
        if (a.dir) { fprintf(stderr, "polysimp reconstruct-tiles: more than one directory ('%s')\n", o); return 1; }
        a.dir = o;
    }
    if (!a.dir || !a.out) { fprintf(stderr, "polysimp reconstruct-tiles: need DIR and -o OUT.city.jsonl\n"); cli_rtiles_usage(stderr); return 1; }
    if (!read_index(a.dir, &ix, msg, sizeof msg)) return cli_fail("reconstruct-tiles", msg);
    if (a.footprints) {
        psimp_diag diag;
        psimp_result r;
        memset(&diag, 0, sizeof diag);
        r = psimp_footprints_load(a.footprints, NULL, &a.fp, &diag);
        if (r != PSIMP_OK) {
            snprintf(msg, sizeof msg, "%s: %s%s%s", a.footprints, psimp_result_string(r), diag.message[0] ? ": " : "",
                     diag.message);
            free(ix.tiles);
            return cli_fail("reconstruct-tiles", msg);
        }
    }
    if (fabs(ix.scale - 0.001) > 1e-12 && !a.quiet)
        fprintf(stderr, "polysimp: reconstruct-tiles: note: LAS scale %g; the output keeps millimetres\n", ix.scale);
    pids = (pid_t *)calloc(ix.count, sizeof *pids);
    if (!pids) { free(ix.tiles); return cli_fail("reconstruct-tiles", "out of memory"); }
    t0 = cli_now_ms();
    fflush(stdout);
    fflush(stderr);
    while (finished < ix.count) {
        int status;
        pid_t w;
        while (!failed && running < (size_t)a.jobs && next < ix.count) {
            pid_t pid = fork();
            if (pid < 0) {
                snprintf(msg, sizeof msg, "cannot start a process for tile %s: %s", ix.tiles[next].file, strerror(errno));
                cli_fail("reconstruct-tiles", msg);
                failed++;
                break;
            }
            if (pid == 0) _exit(run_tile(&a, &ix, next));
            pids[next++] = pid;
            running++;
        }
        if (running == 0) break;
        w = waitpid(-1, &status, 0);
        if (w < 0) { if (errno == EINTR) continue; cli_fail("reconstruct-tiles", "waitpid failed"); failed++; break; }
        for (k = 0; k < next; ++k) if (pids[k] == w) break;
        if (k == next) continue;
        pids[k] = 0;
        running--;
        finished++;
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
            if (WIFSIGNALED(status)) snprintf(msg, sizeof msg, "tile %s failed: killed by signal %d", ix.tiles[k].file, WTERMSIG(status));
            else snprintf(msg, sizeof msg, "tile %s failed (exit status %d)", ix.tiles[k].file, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
            cli_fail("reconstruct-tiles", msg);
            failed++;
        } else {
            char part[4200];
            FILE *f;
            size_t fe = 0, pts = 0, ct = 0;
            long kb = 0;
            double ms = 0.0;
            snprintf(part, sizeof part, "%s.part%zu.stat", a.out, k);
            f = fopen(part, "r");
            if (!f || fscanf(f, "%zu %zu %zu %ld %lf", &fe, &pts, &ct, &kb, &ms) != 5) {
                snprintf(msg, sizeof msg, "tile %s: its worker left no report", ix.tiles[k].file);
                cli_fail("reconstruct-tiles", msg);
                failed++;
            }
            if (f) fclose(f);
            points += pts;
            cut += ct;
            if (kb > worker_peak) worker_peak = kb;
        }
        cli_progress(&a.quiet, "tiles", (double)finished / (double)ix.count);
    }
    while (running > 0) { int status; if (waitpid(-1, &status, 0) > 0) running--; else if (errno != EINTR) break; }
    if (!failed && cut && !a.allow_cut) {
        snprintf(msg, sizeof msg, "%zu building(s) cut by the overlap margin (the tiles above): tile again with a larger "
                                  "--overlap, or pass --allow-cut", cut);
        cli_fail("reconstruct-tiles", msg);
        failed++;
    }
    if (!failed && finished == ix.count && merge_parts(&a, &ix, &features, &dropped)) {
        if (dropped && !a.quiet)
            fprintf(stderr, "polysimp: reconstruct-tiles: warning: %zu piece(s) of cut buildings with an id already written "
                            "by another tile: dropped\n", dropped);
        if (a.stats)
        {
            struct rusage ru; /* the workers' processor time, which the machine's load does not inflate */
            double cpu = 0.0;
            if (getrusage(RUSAGE_CHILDREN, &ru) == 0)
                cpu = (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec + (double)ru.ru_stime.tv_sec +
                      1e-6 * (double)ru.ru_stime.tv_usec;
            printf("polysimp stage=tiles tiles=%zu buildings=%zu ms=%.1f points=%zu cut=%zu worker_peak_kb=%ld "
                   "worker_cpu_s=%.2f\n", ix.count, features, cli_now_ms() - t0, points, cut, worker_peak, cpu);
        }
    } else {
        if (!failed && finished != ix.count) cli_fail("reconstruct-tiles", "not every tile ran");
        failed++;
    }
    remove_parts(&a, ix.count);
    psimp_footprints_free(&a.fp);
    free(pids);
    free(ix.tiles);
    return failed ? 1 : 0;
}
