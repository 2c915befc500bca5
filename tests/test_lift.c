/* tests/test_lift.c - the lift (>>lift) and the mesh checker / CityJSON writer (>>mesh) on
 * hand-made partitions: full grids of rectangles whose cells are labelled by hand-made planes. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"

/* ---- a full grid partition: vertical lines x = xs[i], horizontal y = ys[j] ---- */
typedef struct grid_part {
    psimp_partition p;
    int nx, ny; /* cells */
} grid_part;

static psimp_result grid_make(const double *xs, int nxl, const double *ys, int nyl, grid_part *g)
{
    psimp_partition *p = &g->p;
    int nx = nxl - 1, ny = nyl - 1, i, j, k;
    double cx = 0.5 * (xs[0] + xs[nx]), cy = 0.5 * (ys[0] + ys[ny]);
    double s = 0.5 * sqrt((xs[nx] - xs[0]) * (xs[nx] - xs[0]) + (ys[ny] - ys[0]) * (ys[ny] - ys[0]));
    memset(g, 0, sizeof(*g));
    g->nx = nx; g->ny = ny;
    p->frame.cx = cx; p->frame.cy = cy; p->frame.scale = s;
    p->box[0] = xs[0]; p->box[1] = ys[0]; p->box[2] = xs[nx]; p->box[3] = ys[ny];
    p->line_count = (size_t)(nxl + nyl);
    p->vertex_count = (size_t)(nxl * nyl);
    p->face_count = (size_t)(nx * ny);
    p->halfedge_count = 4 * p->face_count;
    p->segment_count = p->line_count;
    p->line_segment_count = p->line_count;
    p->lines = (psimp_partition_line *)calloc(p->line_count, sizeof(psimp_partition_line));
    p->vertices = (psimp_partition_vertex *)calloc(p->vertex_count, sizeof(psimp_partition_vertex));
    p->faces = (psimp_partition_face *)calloc(p->face_count, sizeof(psimp_partition_face));
    p->halfedges = (psimp_partition_halfedge *)calloc(p->halfedge_count, sizeof(psimp_partition_halfedge));
    p->segments = (psimp_segment2 *)calloc(p->segment_count, sizeof(psimp_segment2));
    p->line_segments = (psimp_index *)calloc(p->line_segment_count, sizeof(psimp_index));
    if (!p->lines || !p->vertices || !p->faces || !p->halfedges || !p->segments || !p->line_segments)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < nxl; ++i) { /* vertical line i: x = xs[i], one segment over the full height */
        psimp_partition_line *L = &p->lines[i];
        L->line.a = 1.0; L->line.b = 0.0; L->line.c = -(xs[i] - cx) / s;
        L->segment_first = (psimp_index)i; L->segment_count = 1;
        L->is_boundary = (i == 0 || i == nx);
        p->segments[i].x0 = xs[i]; p->segments[i].y0 = ys[0]; p->segments[i].x1 = xs[i]; p->segments[i].y1 = ys[ny];
        p->line_segments[i] = (psimp_index)i;
    }
    for (j = 0; j < nyl; ++j) {
        psimp_partition_line *L = &p->lines[nxl + j];
        L->line.a = 0.0; L->line.b = 1.0; L->line.c = -(ys[j] - cy) / s;
        L->segment_first = (psimp_index)(nxl + j); L->segment_count = 1;
        L->is_boundary = (j == 0 || j == ny);
        p->segments[nxl + j].x0 = xs[0]; p->segments[nxl + j].y0 = ys[j];
        p->segments[nxl + j].x1 = xs[nx]; p->segments[nxl + j].y1 = ys[j];
        p->line_segments[nxl + j] = (psimp_index)(nxl + j);
    }
    for (j = 0; j < nyl; ++j)
        for (i = 0; i < nxl; ++i) {
            psimp_partition_vertex *v = &p->vertices[j * nxl + i];
            v->x = (xs[i] - cx) / s; v->y = (ys[j] - cy) / s;
            v->line0 = (psimp_index)i; v->line1 = (psimp_index)(nxl + j);
        }
    for (j = 0; j < ny; ++j)
        for (i = 0; i < nx; ++i) {
            int f = j * nx + i, h = 4 * f;
            psimp_index org[4], line[4];
            org[0] = (psimp_index)(j * nxl + i); org[1] = (psimp_index)(j * nxl + i + 1);
            org[2] = (psimp_index)((j + 1) * nxl + i + 1); org[3] = (psimp_index)((j + 1) * nxl + i);
            line[0] = (psimp_index)(nxl + j); line[1] = (psimp_index)(i + 1);
            line[2] = (psimp_index)(nxl + j + 1); line[3] = (psimp_index)i;
            p->faces[f].first = (psimp_index)h; p->faces[f].count = 4;
            for (k = 0; k < 4; ++k) {
                p->halfedges[h + k].origin = org[k];
                p->halfedges[h + k].line = line[k];
                p->halfedges[h + k].face = (psimp_index)f;
                p->halfedges[h + k].twin = PSIMP_NONE;
            }
            if (j > 0) p->halfedges[h].twin = (psimp_index)(4 * ((j - 1) * nx + i) + 2);
            if (j < ny - 1) p->halfedges[h + 2].twin = (psimp_index)(4 * ((j + 1) * nx + i));
            if (i < nx - 1) p->halfedges[h + 1].twin = (psimp_index)(4 * (j * nx + i + 1) + 3);
            if (i > 0) p->halfedges[h + 3].twin = (psimp_index)(4 * (j * nx + i - 1) + 1);
        }
    return PSIMP_OK;
}
static void grid_free(grid_part *g)
{
    free(g->p.lines); free(g->p.vertices); free(g->p.faces); free(g->p.halfedges);
    free(g->p.segments); free(g->p.line_segments);
    memset(g, 0, sizeof(*g));
}

/* ---- a scene: planes as height functions z = a x + b y + c over rectangles ---- */
typedef struct scene_block { double x0, y0, x1, y1, a, b, c; } scene_block; /* plane over a rect */
typedef struct scene {
    size_t n;
    double *xyz;
    int32_t *labels;
    psimp_plane3 planes[16];
    size_t plane_count;
} scene;

/* Samples a regular grid (step metres) over the box; each sample takes the first block that
 * contains it (its plane label k + 1), else the ground z = 0 (plane 0). Noise sigma. */
static void scene_make(scene *s, const double box[4], double step, const scene_block *blocks, int nb, double sigma)
{
    size_t cap, n = 0;
    double x, y;
    int k;
    memset(s, 0, sizeof(*s));
    s->planes[0].nx = 0; s->planes[0].ny = 0; s->planes[0].nz = 1; s->planes[0].d = 0;
    for (k = 0; k < nb; ++k) { /* z = a x + b y + c  <=>  -a x - b y + z - c = 0 */
        double a = blocks[k].a, b = blocks[k].b, c = blocks[k].c, len = sqrt(a * a + b * b + 1.0);
        s->planes[k + 1].nx = -a / len; s->planes[k + 1].ny = -b / len;
        s->planes[k + 1].nz = 1.0 / len; s->planes[k + 1].d = -c / len;
    }
    s->plane_count = (size_t)nb + 1;
    cap = (size_t)(((box[2] - box[0]) / step + 2) * ((box[3] - box[1]) / step + 2));
    s->xyz = (double *)malloc(cap * 3 * sizeof(double));
    s->labels = (int32_t *)malloc(cap * sizeof(int32_t));
    for (y = box[1] + 0.5 * step; y < box[3]; y += step)
        for (x = box[0] + 0.5 * step; x < box[2]; x += step) {
            double z = 0.0;
            int32_t lab = 0;
            for (k = 0; k < nb; ++k)
                if (x >= blocks[k].x0 && x < blocks[k].x1 && y >= blocks[k].y0 && y < blocks[k].y1) {
                    z = blocks[k].a * x + blocks[k].b * y + blocks[k].c;
                    lab = k + 1;
                    break;
                }
            s->xyz[3 * n] = x; s->xyz[3 * n + 1] = y;
            s->xyz[3 * n + 2] = z + sigma * (test_uniform() + test_uniform() + test_uniform() - 1.5);
            s->labels[n] = lab;
            n++;
        }
    s->n = n;
}
static void scene_free(scene *s) { free(s->xyz); free(s->labels); memset(s, 0, sizeof(*s)); }

static psimp_lift_input scene_input(const scene *s, const grid_part *g, const double *facade)
{
    psimp_lift_input in;
    memset(&in, 0, sizeof in);
    in.partition = &g->p;
    in.point_count = s->n;
    in.xyz = s->xyz;
    in.point_planes = s->labels;
    in.plane_count = s->plane_count;
    in.planes = s->planes;
    in.segment_facade = facade;
    return in;
}

static size_t count_kind(const psimp_mesh *m, int kind)
{
    size_t f, n = 0;
    for (f = 0; f < m->face_count; ++f)
        if (m->groups[m->face_group[f]].kind == kind) n++;
    return n;
}

static void check_mesh_valid(const psimp_mesh *m, int closed)
{
    psimp_mesh_check_options o = psimp_mesh_check_options_default();
    psimp_mesh_check_report r;
    o.require_closed = closed;
    CHECK(psimp_mesh_check(m, &o, &r) == PSIMP_OK);
    CHECKM(r.valid, "problems %zu: first kind %d face %u (nonplanar %zu degenerate %zu selfx %zu orient %zu "
           "boundary %zu nonmanifold %zu inverted %zu)", r.problem_count, r.problem_count ? r.problems[0].kind : 0,
           r.problem_count ? r.problems[0].face : 0, r.nonplanar_faces, r.degenerate_faces,
           r.self_intersecting_faces, r.orientation_errors, r.boundary_edges, r.nonmanifold_edges, r.inverted_shells);
    if (closed) CHECKM(r.closed_shells + 1 >= r.shells, "closed %zu of %zu shells", r.closed_shells, r.shells);
    if (closed) {
        size_t g, nb = 0;
        for (g = 0; g < m->group_count; ++g)
            if (m->groups[g].building != PSIMP_NONE && m->groups[g].building + 1 > nb) nb = m->groups[g].building + 1;
        CHECKM(r.valid_shells == nb, "valid shells %zu of %zu buildings", r.valid_shells, nb);
    }
}

/* One flat box building in the middle of a 3 x 3 grid. */
static void test_box_building(void)
{
    static const double xs[4] = {0, 10, 20, 30}, ys[4] = {0, 10, 20, 30}, box[4] = {0, 0, 30, 30};
    scene_block b[1] = {{10, 10, 20, 20, 0, 0, 5}};
    double facade[8] = {0, 1, 1, 0, 0, 1, 1, 0};
    grid_part g;
    scene s;
    psimp_lift_input in;
    psimp_lift_labelling l;
    psimp_mesh m;
    psimp_lift_report rep;
    size_t f;
    test_seed(1);
    CHECK(grid_make(xs, 4, ys, 4, &g) == PSIMP_OK);
    CHECK(psimp_partition_check(&g.p, 0, NULL) == PSIMP_OK);
    scene_make(&s, box, 0.5, b, 1, 0.05);
    in = scene_input(&s, &g, facade);
    CHECK(psimp_lift_label(&in, NULL, &l) == PSIMP_OK);
    CHECK(l.face_count == 9);
    for (f = 0; f < 9; ++f) CHECKM(l.face_label[f] == (f == 4 ? 2u : 0u), "face %zu label %u", f, l.face_label[f]);
    CHECK(l.building_count == 1);
    CHECK(l.assigned_points == s.n && l.unassigned_points == 0);
    CHECK(l.energy_after <= l.energy_before);
    CHECK(l.building_floor && fabs(l.building_floor[0]) < 0.1); /* the fitted ground, z = 0 */
    CHECK(psimp_lift_mesh(&g.p, &l, NULL, &m, &rep) == PSIMP_OK);
    CHECK(rep.valid_solids == 1);
    CHECK(count_kind(&m, PSIMP_SURFACE_ROOF) == 1);
    CHECK(count_kind(&m, PSIMP_SURFACE_WALL) == 4);
    CHECKM(rep.roof_faces == 1 && rep.wall_faces == 4, "roof %zu wall %zu", rep.roof_faces, rep.wall_faces);
    CHECKM(rep.ground_faces >= 3 && rep.ground_faces <= 5, "ground faces %zu", rep.ground_faces);
    CHECK(rep.fallback_regions == 0);
    check_mesh_valid(&m, 1);
    psimp_mesh_free(&m);
    psimp_lift_labelling_free(&l);
    scene_free(&s);
    grid_free(&g);
}


/* Runs label + mesh on a grid scene; returns the mesh (caller frees). */
static void run_scene(const double *xs, int nxl, const double *ys, int nyl, const scene_block *b, int nb,
                      const double *facade, const psimp_lift_options *opt, psimp_mesh *m, psimp_lift_report *rep,
                      psimp_index *labels_out)
{
    grid_part g;
    scene s;
    double box[4];
    psimp_lift_input in;
    psimp_lift_labelling l;
    size_t f;
    test_seed(7);
    CHECK(grid_make(xs, nxl, ys, nyl, &g) == PSIMP_OK);
    CHECK(psimp_partition_check(&g.p, 0, NULL) == PSIMP_OK);
    box[0] = xs[0]; box[1] = ys[0]; box[2] = xs[nxl - 1]; box[3] = ys[nyl - 1];
    scene_make(&s, box, 0.5, b, nb, 0.05);
    in = scene_input(&s, &g, facade);
    CHECK(psimp_lift_label(&in, opt, &l) == PSIMP_OK);
    if (labels_out) for (f = 0; f < l.face_count; ++f) labels_out[f] = l.face_label[f];
    CHECK(psimp_lift_mesh(&g.p, &l, opt, m, rep) == PSIMP_OK);
    psimp_lift_labelling_free(&l);
    scene_free(&s);
    grid_free(&g);
}

static void test_gabled(void)
{
    static const double xs[5] = {0, 10, 15, 20, 30}, ys[4] = {0, 10, 20, 30};
    scene_block b[2] = {{10, 10, 15, 20, 0.5, 0, 0}, {15, 10, 20, 20, -0.5, 0, 15}};
    double facade[9] = {0, 1, 0, 1, 0, 0, 1, 1, 0};
    psimp_index lab[12];
    psimp_mesh m;
    psimp_lift_report rep;
    run_scene(xs, 5, ys, 4, b, 2, facade, NULL, &m, &rep, lab);
    CHECK(lab[5] == 2 && lab[6] == 3 && lab[0] == 0 && lab[4] == 0);
    CHECKM(rep.roof_faces == 2 && rep.wall_faces == 4, "roof %zu wall %zu", rep.roof_faces, rep.wall_faces);
    CHECK(rep.buildings == 1);
    check_mesh_valid(&m, 1);
    psimp_mesh_free(&m);
}

static void test_step_building(void)
{
    static const double xs[5] = {0, 10, 20, 30, 40}, ys[4] = {0, 10, 20, 30};
    scene_block b[2] = {{10, 10, 20, 20, 0, 0, 8}, {20, 10, 30, 20, 0, 0, 5}};
    double facade[9] = {0, 1, 1, 1, 0, 0, 1, 1, 0};
    psimp_mesh m;
    psimp_lift_report rep;
    psimp_mesh_check_report cr;
    run_scene(xs, 5, ys, 4, b, 2, facade, NULL, &m, &rep, NULL);
    /* west, east, the step, and one polygon each for the straight north and south facades (their
     * tops climb the step) */
    CHECKM(rep.roof_faces == 2 && rep.wall_faces == 5, "roof %zu wall %zu", rep.roof_faces, rep.wall_faces);
    check_mesh_valid(&m, 1);
    CHECK(psimp_mesh_check(&m, NULL, &cr) == PSIMP_OK);
    CHECK(cr.closed_shells == 1 && cr.shells == 2);
    psimp_mesh_free(&m);
}

static void test_crossing_planes(void)
{
    static const double xs[5] = {0, 10, 20, 30, 40}, ys[4] = {0, 10, 20, 30};
    scene_block b[2] = {{10, 10, 20, 20, 0, 0.2, 3}, {20, 10, 30, 20, 0, -0.2, 9}};
    double facade[9] = {0, 1, 1, 1, 0, 0, 1, 1, 0};
    psimp_mesh m;
    psimp_lift_report rep;
    run_scene(xs, 5, ys, 4, b, 2, facade, NULL, &m, &rep, NULL);
    /* west, east, the two halves of the wall between the blocks (split where the planes
     * cross), one polygon each for the north and south facades */
    CHECKM(rep.roof_faces == 2 && rep.wall_faces == 6, "roof %zu wall %zu", rep.roof_faces, rep.wall_faces);
    check_mesh_valid(&m, 1);
    psimp_mesh_free(&m);
}

/* z = a x + b y + c as a plane (n . p + d = 0). */
static psimp_plane3 plane_abc(double a, double b, double c)
{
    psimp_plane3 q;
    double len = sqrt(a * a + b * b + 1.0);
    q.nx = -a / len; q.ny = -b / len; q.nz = 1.0 / len; q.d = -c / len;
    return q;
}

/* The gabled roof of test_gabled, but with detected planes that miss the partition's ridge (one
 * end right, the other 0.2 m apart: tilted along the ridge). The refit makes the two roofs
 * meet on the ridge: 2 roofs and 4 walls (the gable ends are single pentagons); without it the
 * ridge needs a sliver wall and each gable end splits. */
static void test_refit_ridge(void)
{
    static const double xs[5] = {0, 10, 15, 20, 30}, ys[4] = {0, 10, 20, 30}, box[4] = {0, 0, 30, 30};
    scene_block b[2] = {{10, 10, 15, 20, 0.5, 0, 0}, {15, 10, 20, 20, -0.5, 0, 15}};
    double facade[9] = {0, 1, 0, 1, 0, 0, 1, 1, 0};
    grid_part g;
    scene s;
    psimp_lift_input in;
    psimp_lift_labelling l;
    psimp_mesh m;
    psimp_lift_report rep;
    psimp_lift_options o = psimp_lift_options_default();
    int pass;
    test_seed(7);
    CHECK(grid_make(xs, 5, ys, 4, &g) == PSIMP_OK);
    scene_make(&s, box, 0.5, b, 2, 0.05);
    s.planes[1] = plane_abc(0.5, 0.01, 0.05 - 0.15);   /* 7.5 at (15, 10), 7.6 at (15, 20) */
    s.planes[2] = plane_abc(-0.5, -0.01, 15.0 + 0.1);  /* 7.5 at (15, 10), 7.4 at (15, 20) */
    in = scene_input(&s, &g, facade);
    for (pass = 0; pass < 2; ++pass) {
        o.no_refit = pass;
        CHECK(psimp_lift_label(&in, &o, &l) == PSIMP_OK);
        CHECK(psimp_lift_mesh(&g.p, &l, &o, &m, &rep) == PSIMP_OK);
        if (pass == 0) {
            const double *p1 = l.label_abc + 3 * 2, *p2 = l.label_abc + 3 * 3;
            double x = 15.0 - l.origin_x, y0 = 10.0 - l.origin_y, y1 = 20.0 - l.origin_y;
            CHECKM(rep.roof_faces == 2 && rep.wall_faces == 4, "roof %zu wall %zu", rep.roof_faces, rep.wall_faces);
            CHECK(fabs((p1[0] * x + p1[1] * y0 + p1[2]) - (p2[0] * x + p2[1] * y0 + p2[2])) < 1e-6);
            CHECK(fabs((p1[0] * x + p1[1] * y1 + p1[2]) - (p2[0] * x + p2[1] * y1 + p2[2])) < 1e-6);
            CHECK(fabs(p1[0] - 0.5) < 0.02 && fabs(p2[0] + 0.5) < 0.02); /* the slopes of the data */
        } else {
            CHECKM(rep.wall_faces > 4, "no refit: wall %zu", rep.wall_faces);
        }
        check_mesh_valid(&m, 1);
        psimp_mesh_free(&m);
        psimp_lift_labelling_free(&l);
    }
    scene_free(&s);
    grid_free(&g);
}

/* A flat building crossed by three columns of cells too thin to hold a point: the middle column
 * touches only empty cells, yet takes the roof (empty cells pass candidates through), so the
 * roof has no hole: 1 roof, 4 walls. */
static void test_empty_strip(void)
{
    static const double xs[8] = {0, 10, 14.85, 14.95, 15.05, 15.15, 20, 30}, ys[4] = {0, 10, 20, 30};
    scene_block b[1] = {{10, 10, 20, 20, 0, 0, 6}};
    double facade[12] = {0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 1, 0};
    psimp_index lab[21];
    psimp_mesh m;
    psimp_lift_report rep;
    int f, roof = 0;
    run_scene(xs, 8, ys, 4, b, 1, facade, NULL, &m, &rep, lab);
    for (f = 0; f < 21; ++f) roof += lab[f] != 0;
    CHECKM(roof == 5, "%d roof cells", roof);
    CHECKM(rep.roof_faces == 1 && rep.wall_faces == 4, "roof %zu wall %zu", rep.roof_faces, rep.wall_faces);
    check_mesh_valid(&m, 1);
    psimp_mesh_free(&m);
}

/* A 3 x 3 block building whose middle cell has no point: the smoothness gives it the roof. */
static void test_empty_cell(void)
{
    static const double xs[6] = {0, 10, 20, 30, 40, 50}, ys[6] = {0, 10, 20, 30, 40, 50}, box[4] = {0, 0, 50, 50};
    scene_block b[1] = {{10, 10, 40, 40, 0, 0, 6}};
    double facade[12] = {0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0};
    grid_part g;
    scene s;
    psimp_lift_input in;
    psimp_mesh m;
    psimp_lift_report rep;
    size_t i, k = 0, f;
    CHECK(grid_make(xs, 6, ys, 6, &g) == PSIMP_OK);
    scene_make(&s, box, 0.5, b, 1, 0.05);
    for (i = 0; i < s.n; ++i) { /* drop the points of the middle cell */
        double x = s.xyz[3 * i], y = s.xyz[3 * i + 1];
        if (x > 20 && x < 30 && y > 20 && y < 30) continue;
        memmove(s.xyz + 3 * k, s.xyz + 3 * i, 3 * sizeof(double));
        s.labels[k++] = s.labels[i];
    }
    s.n = k;
    in = scene_input(&s, &g, facade);
    CHECK(psimp_lift(&in, NULL, &m, &rep) == PSIMP_OK);
    CHECKM(rep.roof_faces == 1 && rep.wall_faces == 4, "roof %zu wall %zu", rep.roof_faces, rep.wall_faces);
    for (f = 0; f < m.face_count; ++f)
        if (m.groups[m.face_group[f]].kind == PSIMP_SURFACE_ROOF)
            CHECKM(m.face_offsets[f + 1] - m.face_offsets[f] == 4, "roof has %u vertices",
                   m.face_offsets[f + 1] - m.face_offsets[f]);
    CHECK(rep.buildings == 1);
    check_mesh_valid(&m, 1);
    psimp_mesh_free(&m);
    scene_free(&s);
    grid_free(&g);
}

/* Terrain mode: the middle cell of a 3 x 3 grid holds a flat roof's points in a strip along one
 * side only (a deck beside water: no point elsewhere in the cell), the other cells ground.
 * share: the strip's share of the cell; step: its point spacing (the ground's is 0.5 m). The
 * cell's label: ground when the points cover under half of it, whether there are few of them or
 * many in the strip, the roof when they cover most of it. */
static psimp_index clumped_cell_label(double share, double step)
{
    static const double xs[4] = {0, 10, 20, 30}, ys[4] = {0, 10, 20, 30};
    double facade[8] = {0, 1, 1, 0, 0, 1, 1, 0}, x, y, *xyz;
    int32_t *lab;
    uint8_t *gr;
    psimp_plane3 roof = {0.0, 0.0, 1.0, -6.0};
    grid_part g;
    psimp_terrain T;
    psimp_lift_input in;
    psimp_lift_labelling l;
    size_t n = 0, cap = 6000;
    psimp_index out = PSIMP_NONE;
    xyz = (double *)malloc(cap * 3 * sizeof(double));
    lab = (int32_t *)malloc(cap * sizeof(int32_t));
    gr = (uint8_t *)malloc(cap);
    CHECK(xyz && lab && gr && grid_make(xs, 4, ys, 4, &g) == PSIMP_OK);
    for (y = 0.25; y < 30.0; y += 0.5)
        for (x = 0.25; x < 30.0; x += 0.5) {
            if (x > 10 && x < 20 && y > 10 && y < 20) continue; /* the middle cell: below */
            xyz[3 * n] = x; xyz[3 * n + 1] = y; xyz[3 * n + 2] = 0.0; lab[n] = -1; gr[n++] = 1;
        }
    for (y = 10.0 + 0.5 * step; y < 10.0 + 10.0 * share; y += step)
        for (x = 10.0 + 0.5 * step; x < 20.0 && n < cap; x += step) {
            xyz[3 * n] = x; xyz[3 * n + 1] = y; xyz[3 * n + 2] = 6.0; lab[n] = 0; gr[n++] = 0;
        }
    CHECK(n < cap && psimp_terrain_build(xyz, n, gr, 1.0, NULL, &T) == PSIMP_OK);
    memset(&in, 0, sizeof in);
    in.partition = &g.p; in.point_count = n; in.xyz = xyz; in.point_planes = lab;
    in.plane_count = 1; in.planes = &roof; in.segment_facade = facade;
    in.terrain = &T; in.point_spacing = 0.5;
    if (psimp_lift_label(&in, NULL, &l) == PSIMP_OK) {
        out = l.face_label[4];
        psimp_lift_labelling_free(&l);
    } else CHECK(0);
    psimp_terrain_free(&T);
    grid_free(&g);
    free(xyz); free(lab); free(gr);
    return out;
}

static void test_clumped_cell(void)
{
    psimp_index few = clumped_cell_label(0.35, 0.5), many = clumped_cell_label(0.4, 0.25);
    psimp_index most = clumped_cell_label(0.8, 0.5);
    CHECKM(few == 0, "a third of the cell with points at the spacing: label %u", few);
    CHECKM(many == 0, "two fifths of the cell with points at half the spacing: label %u", many);
    CHECKM(most == 1, "four fifths of the cell with points: label %u", most);
}

/* Options: no ground, no bottoms; the checker then sees open building shells. */
static void test_options_and_utm(void)
{
    static const double xs[4] = {0, 10, 20, 30}, ys[4] = {0, 10, 20, 30};
    double ux[4], uy[4];
    scene_block b[1] = {{10, 10, 20, 20, 0, 0, 5}};
    double facade[8] = {0, 1, 1, 0, 0, 1, 1, 0};
    psimp_lift_options o = psimp_lift_options_default();
    psimp_mesh m, mu;
    psimp_lift_report rep;
    psimp_mesh_check_report cr;
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    scene_block bu[1];
    size_t i;
    o.no_ground = 1;
    o.no_bottoms = 1;
    run_scene(xs, 4, ys, 4, b, 1, facade, &o, &m, &rep, NULL);
    CHECK(rep.ground_faces == 0 && rep.roof_faces == 1 && rep.wall_faces == 4);
    CHECK(psimp_mesh_check(&m, NULL, &cr) == PSIMP_OK && cr.valid && cr.boundary_edges == 4);
    co.require_closed = 1;
    CHECK(psimp_mesh_check(&m, &co, &cr) == PSIMP_OK && !cr.valid);
    CHECK(cr.problem_count == 4 && cr.problems[0].kind == PSIMP_MESH_PROBLEM_BOUNDARY);
    /* the same scene at UTM-like coordinates gives the same mesh shifted, to the micrometre */
    for (i = 0; i < 4; ++i) { ux[i] = xs[i] + 548875.0; uy[i] = ys[i] + 4176972.0; }
    bu[0] = b[0];
    bu[0].x0 += 548875.0; bu[0].x1 += 548875.0; bu[0].y0 += 4176972.0; bu[0].y1 += 4176972.0;
    run_scene(ux, 4, uy, 4, bu, 1, facade, &o, &mu, &rep, NULL);
    CHECK(mu.vertex_count == m.vertex_count && mu.face_count == m.face_count);
    if (mu.vertex_count == m.vertex_count)
        for (i = 0; i < m.vertex_count; ++i) {
            CHECK(fabs(mu.positions[3 * i] - 548875.0 - m.positions[3 * i]) < 1e-6);
            CHECK(fabs(mu.positions[3 * i + 1] - 4176972.0 - m.positions[3 * i + 1]) < 1e-6);
            CHECK(fabs(mu.positions[3 * i + 2] - m.positions[3 * i + 2]) < 1e-6);
        }
    psimp_mesh_free(&m);
    psimp_mesh_free(&mu);
}

/* ---- mesh checker on broken meshes ---- */
static void mesh_copy(const psimp_mesh *a, psimp_mesh *b)
{
    *b = *a;
    b->positions = (double *)malloc(a->vertex_count * 3 * sizeof(double));
    b->face_offsets = (psimp_index *)malloc((a->face_count + 1) * sizeof(psimp_index));
    b->face_indices = (psimp_index *)malloc(a->face_offsets[a->face_count] * sizeof(psimp_index));
    b->face_group = (psimp_index *)malloc(a->face_count * sizeof(psimp_index));
    b->groups = (psimp_mesh_group *)malloc(a->group_count * sizeof(psimp_mesh_group));
    memcpy(b->positions, a->positions, a->vertex_count * 3 * sizeof(double));
    memcpy(b->face_offsets, a->face_offsets, (a->face_count + 1) * sizeof(psimp_index));
    memcpy(b->face_indices, a->face_indices, a->face_offsets[a->face_count] * sizeof(psimp_index));
    memcpy(b->face_group, a->face_group, a->face_count * sizeof(psimp_index));
    memcpy(b->groups, a->groups, a->group_count * sizeof(psimp_mesh_group));
}
static void mesh_copy_free(psimp_mesh *b)
{
    free(b->positions); free(b->face_offsets); free(b->face_indices); free(b->face_group); free(b->groups);
}
static size_t first_face_of(const psimp_mesh *m, int kind)
{
    size_t f;
    for (f = 0; f < m->face_count; ++f)
        if (m->groups[m->face_group[f]].kind == kind && m->groups[m->face_group[f]].building != PSIMP_NONE) return f;
    return 0;
}

static void test_checker_broken(void)
{
    static const double xs[4] = {0, 10, 20, 30}, ys[4] = {0, 10, 20, 30};
    scene_block b[1] = {{10, 10, 20, 20, 0, 0, 5}};
    double facade[8] = {0, 1, 1, 0, 0, 1, 1, 0};
    psimp_mesh m, c;
    psimp_lift_report rep;
    psimp_mesh_check_report r;
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    size_t f, s, n, i;
    co.require_closed = 1;
    run_scene(xs, 4, ys, 4, b, 1, facade, NULL, &m, &rep, NULL);
    CHECK(psimp_mesh_check(&m, &co, &r) == PSIMP_OK && r.valid && r.closed_shells == 1);
    /* a reversed roof: orientation */
    mesh_copy(&m, &c);
    f = first_face_of(&c, PSIMP_SURFACE_ROOF);
    s = c.face_offsets[f]; n = c.face_offsets[f + 1] - s;
    for (i = 0; i < n / 2; ++i) { psimp_index x = c.face_indices[s + i]; c.face_indices[s + i] = c.face_indices[s + n - 1 - i]; c.face_indices[s + n - 1 - i] = x; }
    CHECK(psimp_mesh_check(&c, &co, &r) == PSIMP_OK && !r.valid && r.orientation_errors == n);
    mesh_copy_free(&c);
    /* a missing wall: boundary edges */
    mesh_copy(&m, &c);
    f = first_face_of(&c, PSIMP_SURFACE_WALL);
    c.face_group[f] = 0; /* move it out of the building's shell */
    CHECK(psimp_mesh_check(&c, &co, &r) == PSIMP_OK && !r.valid && r.boundary_edges > 0);
    CHECK(r.problems[0].kind == PSIMP_MESH_PROBLEM_BOUNDARY);
    mesh_copy_free(&c);
    /* a raised roof corner: non-planar roof (walls stay vertical planes) */
    mesh_copy(&m, &c);
    f = first_face_of(&c, PSIMP_SURFACE_ROOF);
    c.positions[3 * (size_t)c.face_indices[c.face_offsets[f]] + 2] += 0.1;
    CHECK(psimp_mesh_check(&c, &co, &r) == PSIMP_OK && !r.valid && r.nonplanar_faces == 1);
    CHECK(r.max_planarity_error > 0.02 && r.max_planarity_error < 0.1);
    CHECK(r.valid_shells == 0); /* the walls after the roof do not make the shell valid again */
    mesh_copy_free(&c);
    /* everything reversed: consistent but inside out */
    mesh_copy(&m, &c);
    for (f = 0; f < c.face_count; ++f) {
        s = c.face_offsets[f]; n = c.face_offsets[f + 1] - s;
        for (i = 0; i < n / 2; ++i) { psimp_index x = c.face_indices[s + i]; c.face_indices[s + i] = c.face_indices[s + n - 1 - i]; c.face_indices[s + n - 1 - i] = x; }
    }
    CHECK(psimp_mesh_check(&c, &co, &r) == PSIMP_OK && !r.valid && r.inverted_shells == 1 && r.orientation_errors == 0);
    mesh_copy_free(&c);
    /* a repeated vertex and an out-of-range index */
    mesh_copy(&m, &c);
    f = first_face_of(&c, PSIMP_SURFACE_ROOF);
    c.face_indices[c.face_offsets[f] + 1] = c.face_indices[c.face_offsets[f]];
    CHECK(psimp_mesh_check(&c, &co, &r) == PSIMP_OK && r.degenerate_faces == 1 && r.valid_shells == 0);
    c.face_indices[c.face_offsets[f] + 1] = (psimp_index)c.vertex_count;
    CHECK(psimp_mesh_check(&c, &co, &r) == PSIMP_OK && r.index_errors == 1 && !r.valid);
    mesh_copy_free(&c);
    psimp_mesh_free(&m);
}

static void test_checker_bowtie(void)
{
    double pos[12] = {0, 0, 0, 2, 2, 0, 2, 0, 0, 0, 1, 0};
    psimp_index off[2] = {0, 4}, idx[4] = {0, 1, 2, 3};
    psimp_mesh m;
    psimp_mesh_check_report r;
    memset(&m, 0, sizeof m);
    m.vertex_count = 4; m.positions = pos; m.face_count = 1; m.face_offsets = off; m.face_indices = idx;
    CHECK(psimp_mesh_check(&m, NULL, &r) == PSIMP_OK);
    CHECK(r.self_intersecting_faces == 1 && !r.valid && r.problems[0].kind == PSIMP_MESH_PROBLEM_SELF_INTERSECTION);
    idx[1] = 2; idx[2] = 1; /* now a proper square */
    CHECK(psimp_mesh_check(&m, NULL, &r) == PSIMP_OK && r.self_intersecting_faces == 0 && r.boundary_edges == 4);
    CHECK(psimp_mesh_check(NULL, NULL, &r) == PSIMP_ERR_INVALID_ARGUMENT);
}

/* ---- CityJSON ---- */
typedef struct membuf { char *data; size_t n, cap; int fail_after; } membuf;
static int membuf_write(void *user, const void *data, size_t size)
{
    membuf *b = (membuf *)user;
    if (b->fail_after >= 0 && b->fail_after-- == 0) return 1;
    if (b->n + size + 1 > b->cap) {
        b->cap = 2 * (b->n + size + 1);
        b->data = (char *)realloc(b->data, b->cap);
    }
    memcpy(b->data + b->n, data, size);
    b->n += size;
    b->data[b->n] = '\0';
    return 0;
}
static int json_balanced(const char *s)
{
    int depth_b = 0, depth_s = 0, in_str = 0;
    for (; *s; ++s) {
        if (in_str) { if (*s == '\\') ++s; else if (*s == '"') in_str = 0; continue; }
        if (*s == '"') in_str = 1;
        else if (*s == '{') depth_b++;
        else if (*s == '}') { if (--depth_b < 0) return 0; }
        else if (*s == '[') depth_s++;
        else if (*s == ']') { if (--depth_s < 0) return 0; }
    }
    return depth_b == 0 && depth_s == 0 && !in_str;
}
static size_t count_str(const char *s, const char *w)
{
    size_t n = 0, k = strlen(w);
    for (; (s = strstr(s, w)) != NULL; s += k) n++;
    return n;
}

static void test_cityjson(void)
{
    static const double xs[6] = {0, 10, 20, 30, 40, 50}, ys[4] = {0, 10, 20, 30};
    scene_block b[2] = {{10, 10, 20, 20, 0, 0, 5}, {30, 10, 40, 20, 0.3, 0, -4}};
    double facade[10] = {0, 1, 1, 1, 1, 0, 0, 1, 1, 0};
    psimp_mesh m;
    psimp_lift_report rep;
    psimp_cityjson_options o = psimp_cityjson_options_default();
    membuf buf;
    const char *v, *t;
    long long iv[3];
    double tr[3];
    size_t f;
    int found = 0;
    run_scene(xs, 6, ys, 4, b, 2, facade, NULL, &m, &rep, NULL);
    CHECK(rep.buildings == 2);
    memset(&buf, 0, sizeof buf);
    buf.fail_after = -1;
    o.reference_system = "https://www.opengis.net/def/crs/EPSG/0/32631";
    CHECK(psimp_cityjson_write(&m, &o, membuf_write, &buf) == PSIMP_OK);
    CHECK(buf.data && json_balanced(buf.data));
    if (buf.data) {
        CHECK(strncmp(buf.data, "{\"type\":\"CityJSON\",\"version\":\"2.0\"", 34) == 0);
        CHECK(count_str(buf.data, "\"type\":\"Building\"") == 2);
        CHECK(count_str(buf.data, "\"type\":\"Solid\"") == 2);
        CHECK(count_str(buf.data, "\"lod\":\"2.2\"") == 2);
        CHECK(count_str(buf.data, "RoofSurface") == 2 && count_str(buf.data, "WallSurface") == 2);
        CHECK(strstr(buf.data, "\"transform\":{\"scale\":[0.001,0.001,0.001],\"translate\":[") != NULL);
        CHECK(strstr(buf.data, "\"referenceSystem\":\"https://www.opengis.net/def/crs/EPSG/0/32631\"") != NULL);
        v = strstr(buf.data, "\"vertices\":[");
        t = strstr(buf.data, "\"translate\":[");
        CHECK(v && t);
        if (v && t && sscanf(v, "\"vertices\":[\n[%lld,%lld,%lld]", &iv[0], &iv[1], &iv[2]) == 3 &&
            sscanf(t, "\"translate\":[%lf,%lf,%lf]", &tr[0], &tr[1], &tr[2]) == 3) {
            double x = tr[0] + 0.001 * (double)iv[0], y = tr[1] + 0.001 * (double)iv[1], z = tr[2] + 0.001 * (double)iv[2];
            for (f = 0; f < m.vertex_count; ++f)
                if (fabs(m.positions[3 * f] - x) < 6e-4 && fabs(m.positions[3 * f + 1] - y) < 6e-4 &&
                    fabs(m.positions[3 * f + 2] - z) < 6e-4) found = 1;
        }
        CHECK(found);
    }
    /* a failing callback is an I/O error */
    buf.n = 0;
    buf.fail_after = 0;
    CHECK(psimp_cityjson_write(&m, &o, membuf_write, &buf) == PSIMP_ERR_IO);
    free(buf.data);
    psimp_mesh_free(&m);
}

/* A hand-made labelling of grid g: per face a label (0: ground) and a building (-1: none); label k
 * is z = abc[k][0] x + abc[k][1] y + abc[k][2] in world coordinates. Free with
 * psimp_lift_labelling_free. */
static void hand_labelling(const grid_part *g, const int *lab, const int *bld, int nb, const double (*abc)[3], int nl,
                           psimp_lift_labelling *l)
{
    size_t f, F = g->p.face_count;
    int k;
    memset(l, 0, sizeof(*l));
    l->face_count = F;
    l->face_label = (psimp_index *)test_malloc(NULL, F * sizeof(psimp_index));
    l->face_building = (psimp_index *)test_malloc(NULL, F * sizeof(psimp_index));
    l->label_count = (size_t)nl;
    l->label_abc = (double *)test_malloc(NULL, (size_t)nl * 3 * sizeof(double));
    l->origin_x = g->p.frame.cx;
    l->origin_y = g->p.frame.cy;
    l->building_count = (size_t)nb;
    for (f = 0; f < F; ++f) {
        l->face_label[f] = (psimp_index)lab[f];
        l->face_building[f] = bld[f] < 0 ? PSIMP_NONE : (psimp_index)bld[f];
    }
    for (k = 0; k < nl; ++k) {
        l->label_abc[3 * k] = abc[k][0];
        l->label_abc[3 * k + 1] = abc[k][1];
        l->label_abc[3 * k + 2] = abc[k][2] + abc[k][0] * l->origin_x + abc[k][1] * l->origin_y;
    }
}

/* 1 when no mesh vertex is used by faces of two different buildings. */
static int buildings_apart(const psimp_mesh *m)
{
    psimp_index *owner = (psimp_index *)malloc((m->vertex_count + 1) * sizeof(psimp_index));
    size_t f, j;
    int ok = 1;
    for (j = 0; j < m->vertex_count; ++j) owner[j] = PSIMP_NONE;
    for (f = 0; f < m->face_count; ++f) {
        psimp_index b = m->groups[m->face_group[f]].building;
        if (b == PSIMP_NONE) continue;
        for (j = m->face_offsets[f]; j < m->face_offsets[f + 1]; ++j) {
            psimp_index v = m->face_indices[j];
            if (owner[v] != PSIMP_NONE && owner[v] != b) ok = 0;
            owner[v] = b;
        }
    }
    free(owner);
    return ok;
}

/* Smallest distance between two distinct vertices used by one building (val3dity merges vertices
 * closer than its snap tolerance, 1 mm by default). */
static double building_min_gap(const psimp_mesh *m)
{
    psimp_index *owner = (psimp_index *)malloc((m->vertex_count + 1) * sizeof(psimp_index));
    size_t f, i, j;
    double best = HUGE_VAL;
    for (i = 0; i < m->vertex_count; ++i) owner[i] = PSIMP_NONE;
    for (f = 0; f < m->face_count; ++f)
        for (j = m->face_offsets[f]; j < m->face_offsets[f + 1]; ++j)
            if (m->groups[m->face_group[f]].building != PSIMP_NONE) owner[m->face_indices[j]] = m->groups[m->face_group[f]].building;
    for (i = 0; i < m->vertex_count; ++i)
        for (j = i + 1; j < m->vertex_count; ++j) {
            const double *a = m->positions + 3 * i, *b = m->positions + 3 * j;
            double d = sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
            if (owner[i] != PSIMP_NONE && owner[i] == owner[j] && d < best) best = d;
        }
    free(owner);
    return best;
}

/* Lowest z of building b's vertices. */
static double building_min_z(const psimp_mesh *m, psimp_index b)
{
    size_t f, j;
    double z = HUGE_VAL;
    for (f = 0; f < m->face_count; ++f)
        if (m->groups[m->face_group[f]].building == b)
            for (j = m->face_offsets[f]; j < m->face_offsets[f + 1]; ++j)
                if (m->positions[3 * (size_t)m->face_indices[j] + 2] < z) z = m->positions[3 * (size_t)m->face_indices[j] + 2];
    return z;
}

/* Row houses of different heights and roofs touching each other (each its own building), an
 * L-shaped building touching the last of them and the box border, and a tiny building in the box
 * corner: every building a valid solid of its own, written as a Solid; the floors given are used
 * (one above its roof is lowered under it). */
static void test_touching_solids(void)
{
    static const double xs[7] = {0, 0.4, 10, 16, 22, 28, 40}, ys[6] = {0, 0.4, 10, 15, 20, 30};
    static const double abc[8][3] = {
        {0.01, 0.005, 0.2},                          /* ground, slightly sloped */
        {0, 0.4, 4 - 4}, {0, -0.4, 4 + 8},           /* gable of house 1, ridge 6 m at y = 15 */
        {0, 0, 9},                                   /* flat house 2 */
        {0, 0.3, 3 - 3}, {0, -0.3, 3 + 6},           /* lower gable of house 3, ridge 4.5 m */
        {0, 0, 3},                                   /* the tiny building */
        {0, 0, 5}};                                  /* the L */
    int lab[30], bld[30], i, j, pass;
    grid_part g;
    psimp_lift_labelling l;
    psimp_mesh m;
    psimp_lift_report rep;
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    psimp_mesh_check_report cr;
    membuf buf;
    CHECK(grid_make(xs, 7, ys, 6, &g) == PSIMP_OK);
    for (i = 0; i < 30; ++i) { lab[i] = 0; bld[i] = -1; }
#define CELL(ii, jj) ((jj) * 6 + (ii))
    lab[CELL(0, 0)] = 6; bld[CELL(0, 0)] = 0;
    lab[CELL(2, 2)] = 1; lab[CELL(2, 3)] = 2; bld[CELL(2, 2)] = bld[CELL(2, 3)] = 1;
    lab[CELL(3, 2)] = 3; lab[CELL(3, 3)] = 3; bld[CELL(3, 2)] = bld[CELL(3, 3)] = 2;
    lab[CELL(4, 2)] = 4; lab[CELL(4, 3)] = 5; bld[CELL(4, 2)] = bld[CELL(4, 3)] = 3;
    lab[CELL(5, 3)] = lab[CELL(5, 4)] = lab[CELL(4, 4)] = 7;
    bld[CELL(5, 3)] = bld[CELL(5, 4)] = bld[CELL(4, 4)] = 4;
#undef CELL
    for (pass = 0; pass < 2; ++pass) {
        hand_labelling(&g, lab, bld, 5, abc, 8, &l);
        if (pass == 1) { /* given floors: one far down, one above its roof */
            l.building_floor = (double *)test_malloc(NULL, 5 * sizeof(double));
            for (j = 0; j < 5; ++j) l.building_floor[j] = -0.5 - j;
            l.building_floor[0] = 10.0;
        }
        CHECK(psimp_lift_mesh(&g.p, &l, NULL, &m, &rep) == PSIMP_OK);
        CHECKM(rep.buildings == 5 && rep.valid_solids == 5, "pass %d: %zu of %zu valid", pass, rep.valid_solids,
               rep.buildings);
        check_mesh_valid(&m, 1);
        co.require_closed = 1;
        CHECK(psimp_mesh_check(&m, &co, &cr) == PSIMP_OK);
        CHECK(cr.valid_shells == 5);
        CHECK(buildings_apart(&m));
        CHECK(building_min_gap(&m) > 0.001);
        /* the touching houses: one roof polygon per plane, each house 4 walls around */
        CHECKM(rep.roof_faces == 7, "roof faces %zu", rep.roof_faces);
        if (pass == 0) {
            /* default floor: the lowest ground height at the building's vertices */
            CHECKM(fabs(building_min_z(&m, 2) - (0.2 + 0.01 * 16 + 0.005 * 10)) < 1e-9, "floor %g", building_min_z(&m, 2));
        } else {
            CHECK(fabs(building_min_z(&m, 2) + 2.5) < 1e-9);
            CHECK(fabs(building_min_z(&m, 4) + 4.5) < 1e-9);
            CHECKM(building_min_z(&m, 0) < 3.0 && building_min_z(&m, 0) > 2.5, "tiny floor %g", building_min_z(&m, 0));
        }
        memset(&buf, 0, sizeof buf);
        buf.fail_after = -1;
        CHECK(psimp_cityjson_write(&m, NULL, membuf_write, &buf) == PSIMP_OK);
        CHECK(buf.data && count_str(buf.data, "\"type\":\"Solid\"") == 5);
        CHECK(buf.data && count_str(buf.data, "MultiSurface") == 0);
        free(buf.data);
        psimp_mesh_free(&m);
        psimp_lift_labelling_free(&l);
    }
    /* the same without bottoms is open, and the checker says so */
    hand_labelling(&g, lab, bld, 5, abc, 8, &l);
    {
        psimp_lift_options o = psimp_lift_options_default();
        o.no_bottoms = 1;
        CHECK(psimp_lift_mesh(&g.p, &l, &o, &m, &rep) == PSIMP_OK);
        CHECK(rep.valid_solids == 0);
        psimp_mesh_free(&m);
    }
    /* a non-finite floor is refused */
    l.building_floor = (double *)test_malloc(NULL, 5 * sizeof(double));
    for (j = 0; j < 5; ++j) l.building_floor[j] = 0.0;
    l.building_floor[3] = HUGE_VAL;
    CHECK(psimp_lift_mesh(&g.p, &l, NULL, &m, &rep) == PSIMP_ERR_NONFINITE);
    psimp_lift_labelling_free(&l);
    grid_free(&g);
}

/* Saddles: four cells of one building around a vertex, high-low-mid-low (the two upper ones
 * would touch along one vertical edge, used by four walls), and a building of two wings touching
 * at a corner only. Both come out valid solids, no two vertices within 1 mm. */
static void test_saddles(void)
{
    static const double xs[5] = {0, 10, 20, 30, 40}, ys[5] = {0, 10, 20, 30, 40};
    static const double abc[4][3] = {{0, 0, 0}, {0, 0, 9}, {0, 0, 5}, {0.05, 0.02, 6}};
    int lab[16], bld[16], i, pass;
    grid_part g;
    psimp_lift_labelling l;
    psimp_mesh m;
    psimp_lift_report rep;
    CHECK(grid_make(xs, 5, ys, 5, &g) == PSIMP_OK);
    for (pass = 0; pass < 2; ++pass) {
        for (i = 0; i < 16; ++i) { lab[i] = 0; bld[i] = -1; }
        /* the vertex (20, 20): cells 10 (NE), 9 (NW), 5 (SW), 6 (SE) */
        lab[10] = 1; lab[5] = 3; bld[10] = bld[5] = 0;
        if (pass == 0) { lab[9] = lab[6] = 2; bld[9] = bld[6] = 0; }
        hand_labelling(&g, lab, bld, 1, abc, 4, &l);
        CHECK(psimp_lift_mesh(&g.p, &l, NULL, &m, &rep) == PSIMP_OK);
        CHECKM(rep.valid_solids == 1, "pass %d: %zu valid", pass, rep.valid_solids);
        check_mesh_valid(&m, 1);
        CHECKM(building_min_gap(&m) > 0.001, "pass %d: vertices %g apart", pass, building_min_gap(&m));
        psimp_mesh_free(&m);
        psimp_lift_labelling_free(&l);
    }
    grid_free(&g);
}

/* A roof whose corners are snapped in opposite directions: the flat roof z = 5 over x 10..20.3,
 * y 10..20 shares its corner (20, 10) with a roof 19.8 mm higher there and (20.3, 10) with one
 * 19.8 mm lower (both within snap_z of it at that corner only), and keeps a corner at (20.3, 15)
 * where the lower roof ends. Each snapped corner moves 9.9 mm, within snap_z / 2 of the roof's
 * plane, but the polygon twists and its own (Newell) plane is 1.1 cm from a corner: the lift cuts
 * it into planar pieces and the solid stays valid. */
static void test_twisted_roof(void)
{
    static const double xs[5] = {0, 10, 20, 20.3, 30}, ys[5] = {0, 10, 15, 20, 30};
    static const double abc[4][3] = {{0, 0, 0}, {0, 0, 5}, {0.1, 0, 5.0198 - 2.0}, {0, -0.1, 4.9802 + 1.0}};
    int lab[16], bld[16], i;
    grid_part g;
    psimp_lift_labelling l;
    psimp_mesh m;
    psimp_lift_report rep;
    psimp_mesh_check_options co = psimp_mesh_check_options_default();
    psimp_mesh_check_report cr;
    psimp_result r;
    size_t f, high = 0;
    CHECK(grid_make(xs, 5, ys, 5, &g) == PSIMP_OK);
    for (i = 0; i < 16; ++i) { lab[i] = 0; bld[i] = -1; }
    lab[1 * 4 + 1] = lab[1 * 4 + 2] = lab[2 * 4 + 1] = lab[2 * 4 + 2] = 1; /* the flat roof */
    lab[0 * 4 + 1] = 2; /* under it at x 10..20: higher at (20, 10) */
    lab[1 * 4 + 3] = 3; /* beside it at x 20.3..30, y 10..15: lower at (20.3, 10) */
    for (i = 0; i < 16; ++i) bld[i] = lab[i] ? 0 : -1;
    hand_labelling(&g, lab, bld, 1, abc, 4, &l);
    CHECK(psimp_lift_mesh(&g.p, &l, NULL, &m, &rep) == PSIMP_OK);
    CHECKM(rep.valid_solids == 1, "%zu valid", rep.valid_solids);
    check_mesh_valid(&m, 1);
    co.require_closed = 1;
    CHECK(psimp_mesh_check(&m, &co, &cr) == PSIMP_OK);
    CHECKM(cr.max_planarity_error < 0.01, "planarity %g", cr.max_planarity_error);
    for (f = 0; f < m.face_count; ++f) { /* the flat roof: more than one piece, all near z = 5 */
        psimp_index k;
        int on = m.groups[m.face_group[f]].kind == PSIMP_SURFACE_ROOF;
        for (k = m.face_offsets[f]; k < m.face_offsets[f + 1]; ++k)
            if (fabs(m.positions[3 * (size_t)m.face_indices[k] + 2] - 5.0) > 0.01) on = 0;
        high += (size_t)on;
    }
    CHECKM(high >= 2, "%zu pieces of the flat roof", high);
    psimp_mesh_free(&m);
    FAULT_INJECT(r, { r = psimp_lift_mesh(&g.p, &l, NULL, &m, NULL); psimp_mesh_free(&m); });
    psimp_lift_labelling_free(&l);
    grid_free(&g);
}

/* Same input twice: identical bytes. */
static void test_determinism(void)
{
    static const double xs[5] = {0, 10, 15, 20, 30}, ys[4] = {0, 10, 20, 30};
    scene_block b[2] = {{10, 10, 15, 20, 0.5, 0, 0}, {15, 10, 20, 20, -0.5, 0, 15}};
    double facade[9] = {0, 1, 0, 1, 0, 0, 1, 1, 0};
    psimp_mesh a, c;
    psimp_lift_report ra, rc;
    run_scene(xs, 5, ys, 4, b, 2, facade, NULL, &a, &ra, NULL);
    run_scene(xs, 5, ys, 4, b, 2, facade, NULL, &c, &rc, NULL);
    CHECK(a.vertex_count == c.vertex_count && a.face_count == c.face_count);
    if (a.vertex_count == c.vertex_count && a.face_count == c.face_count) {
        CHECK(memcmp(a.positions, c.positions, a.vertex_count * 3 * sizeof(double)) == 0);
        CHECK(memcmp(a.face_indices, c.face_indices, a.face_offsets[a.face_count] * sizeof(psimp_index)) == 0);
        CHECK(memcmp(a.face_group, c.face_group, a.face_count * sizeof(psimp_index)) == 0);
    }
    psimp_mesh_free(&a);
    psimp_mesh_free(&c);
}

static int cancel_at_half(void *user, const char *stage, double f)
{
    (void)user; (void)stage;
    return f >= 0.5;
}

static void test_faults_and_errors(void)
{
    static const double xs[5] = {0, 10, 20, 30, 40}, ys[4] = {0, 10, 20, 30}, box[4] = {0, 0, 40, 30};
    scene_block b[2] = {{10, 10, 20, 20, 0, 0.2, 3}, {20, 10, 30, 20, 0, -0.2, 9}};
    double facade[9] = {0, 1, 1, 1, 0, 0, 1, 1, 0};
    grid_part g;
    scene s;
    psimp_lift_input in;
    psimp_lift_options o = psimp_lift_options_default();
    psimp_mesh m;
    psimp_mesh_check_report cr;
    psimp_result r;
    membuf buf;
    int32_t bad;
    CHECK(grid_make(xs, 5, ys, 4, &g) == PSIMP_OK);
    test_seed(3);
    scene_make(&s, box, 1.0, b, 2, 0.05);
    in = scene_input(&s, &g, facade);
    FAULT_INJECT(r, { r = psimp_lift(&in, NULL, &m, NULL); psimp_mesh_free(&m); });
    CHECK(psimp_lift(&in, NULL, &m, NULL) == PSIMP_OK);
    FAULT_INJECT(r, { r = psimp_mesh_check(&m, NULL, &cr); });
    memset(&buf, 0, sizeof buf);
    buf.fail_after = -1;
    FAULT_INJECT(r, { buf.n = 0; r = psimp_cityjson_write(&m, NULL, membuf_write, &buf); });
    free(buf.data);
    psimp_mesh_free(&m);
    /* cancellation, bad arguments */
    o.progress = cancel_at_half;
    CHECK(psimp_lift(&in, &o, &m, NULL) == PSIMP_ERR_CANCELLED && m.face_count == 0 && m.positions == NULL);
    CHECK(psimp_lift(NULL, NULL, &m, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    bad = s.labels[0];
    s.xyz[0] = HUGE_VAL;
    CHECK(psimp_lift(&in, NULL, &m, NULL) == PSIMP_ERR_NONFINITE && m.face_count == 0);
    s.xyz[0] = 0.5;
    s.labels[0] = 99; /* an out-of-range plane label is ignored, not trusted */
    CHECK(psimp_lift(&in, NULL, &m, NULL) == PSIMP_OK);
    psimp_mesh_free(&m);
    s.labels[0] = bad;
    g.p.halfedges[3].twin = 0; /* twins that do not pair */
    CHECK(psimp_lift(&in, NULL, &m, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    scene_free(&s);
    grid_free(&g);
}

/* A small tall tower (6 x 6 m, 15 m) on unknown facade evidence (p_e = 0.5): with the capped
 * pairwise term (default) it stays; with the paper's raw height difference it is flattened. */
static void test_pairwise_cap(void)
{
    static const double xs[4] = {0, 12, 18, 30}, ys[4] = {0, 12, 18, 30};
    scene_block b[1] = {{12, 12, 18, 18, 0, 0, 15}};
    psimp_lift_options o = psimp_lift_options_default();
    psimp_index lab[9];
    psimp_mesh m;
    psimp_lift_report rep;
    run_scene(xs, 4, ys, 4, b, 1, NULL, NULL, &m, &rep, lab);
    CHECK(lab[4] == 2 && rep.buildings == 1);
    check_mesh_valid(&m, 1);
    psimp_mesh_free(&m);
    o.pairwise_cap = -1.0;
    run_scene(xs, 4, ys, 4, b, 1, NULL, &o, &m, &rep, lab);
    CHECK(lab[4] == 0 && rep.buildings == 0);
    psimp_mesh_free(&m);
}

/* One roof detected as two planes a few millimetres apart: one label, one roof polygon. */
static void test_duplicate_planes(void)
{
    static const double xs[5] = {0, 10, 15, 20, 30}, ys[4] = {0, 10, 20, 30}, box[4] = {0, 0, 30, 30};
    scene_block b[2] = {{10, 10, 15, 20, 0, 0, 6}, {15, 10, 20, 20, 0.0002, 0, 6.001}};
    double facade[9] = {0, 1, 0, 1, 0, 0, 1, 1, 0};
    grid_part g;
    scene s;
    psimp_lift_input in;
    psimp_lift_labelling l;
    psimp_mesh m;
    psimp_lift_report rep;
    CHECK(grid_make(xs, 5, ys, 4, &g) == PSIMP_OK);
    scene_make(&s, box, 0.5, b, 2, 0.03);
    in = scene_input(&s, &g, facade);
    CHECK(psimp_lift_label(&in, NULL, &l) == PSIMP_OK);
    CHECK(l.face_label[5] == 2 && l.face_label[6] == 2 && l.label_usable[3] == 0);
    CHECK(psimp_lift_mesh(&g.p, &l, NULL, &m, &rep) == PSIMP_OK);
    CHECKM(rep.roof_faces == 1 && rep.wall_faces == 4, "roof %zu wall %zu", rep.roof_faces, rep.wall_faces);
    check_mesh_valid(&m, 1);
    psimp_mesh_free(&m);
    psimp_lift_labelling_free(&l);
    scene_free(&s);
    grid_free(&g);
}

/* A tower whose roof is a spire: the points rise in a cone over the flat top the labelling gives
 * it (they fit no plane: unassigned). The roof becomes a fan to the apex, the solid stays valid;
 * with no_peaks the top stays flat. A chimney on the same top is no peak. */
static double peaked_tower(int spire, int no_peaks, psimp_lift_report *rep, double *apex_xy_off)
{
    static const double xs[4] = {0, 10, 16, 26}, ys[4] = {0, 10, 16, 26}, box[4] = {0, 0, 26, 26};
    scene_block b[1] = {{10, 10, 16, 16, 0, 0, 14}};
    double facade[8] = {0, 1, 1, 0, 0, 1, 1, 0}, top = -1.0;
    grid_part g;
    scene s;
    psimp_lift_input in;
    psimp_lift_options o = psimp_lift_options_default();
    psimp_mesh m;
    size_t i;
    test_seed(3);
    CHECK(grid_make(xs, 4, ys, 4, &g) == PSIMP_OK);
    scene_make(&s, box, 0.4, b, 1, 0.03);
    for (i = 0; i < s.n; ++i) {
        double dx = s.xyz[3 * i] - 13.0, dy = s.xyz[3 * i + 1] - 13.0, d = sqrt(dx * dx + dy * dy);
        if (spire && d < 2.8) { s.xyz[3 * i + 2] += 12.0 * (1.0 - d / 2.8); s.labels[i] = -1; }
        if (!spire && fabs(dx) < 1.0 && fabs(dy) < 1.0) { s.xyz[3 * i + 2] += 2.5; s.labels[i] = -1; }
    }
    in = scene_input(&s, &g, facade);
    o.no_peaks = no_peaks;
    CHECK(psimp_lift(&in, &o, &m, rep) == PSIMP_OK);
    check_mesh_valid(&m, 1);
    CHECK(rep->valid_solids == 1);
    for (i = 0; i < m.vertex_count; ++i)
        if (m.positions[3 * i + 2] > top) {
            top = m.positions[3 * i + 2];
            *apex_xy_off = hypot(m.positions[3 * i] - 13.0, m.positions[3 * i + 1] - 13.0);
        }
    psimp_mesh_free(&m);
    scene_free(&s);
    grid_free(&g);
    return top;
}

static void test_peaked_roof(void)
{
    psimp_lift_report rep;
    double off = 0.0, top;
    top = peaked_tower(1, 0, &rep, &off);
    CHECKM(rep.peak_roofs == 1, "peak roofs %zu", rep.peak_roofs);
    CHECKM(rep.roof_faces >= 4, "roof faces %zu", rep.roof_faces); /* one triangle per side of the top */
    CHECKM(top > 20.0 && top < 26.5 && off < 0.5, "apex at %.2f m, %.2f m off the axis", top, off);
    top = peaked_tower(1, 1, &rep, &off);
    CHECKM(rep.peak_roofs == 0 && rep.roof_faces == 1 && top < 14.5, "no_peaks: %zu peaks, %zu roof faces, top %.2f",
           rep.peak_roofs, rep.roof_faces, top);
    top = peaked_tower(0, 0, &rep, &off);
    CHECKM(rep.peak_roofs == 0 && top < 14.5, "chimney: %zu peaks, top %.2f", rep.peak_roofs, top);
}

/* A conical tower roof beside a gabled roof, with the cell of the tower's middle holding some
 * gable points too (as when a ridge's line crosses the tower's foot). The cone's points, of its
 * eave plane (PSIMP_LIFT_PLANE_CONE), stand on that eave, not on the gable below them: were they
 * as cheap for the gable, the cell would take the gable, and the tower its peak in neither
 * face. */
static void test_cone_on_its_eave(void)
{
    static const double xs[6] = {0, 10, 13.5, 16.5, 20, 30}, ys[4] = {0, 10.5, 15.5, 26}, box[4] = {0, 0, 30, 26};
    scene_block b[1] = {{10, 10.5, 20, 15.5, 0.3, 0.0, 5.0}};
    double facade[10] = {0, 1, 1, 1, 1, 0, 0, 1, 1, 0}; /* the tower's sides too, as its outline gives */
    unsigned char flags[3] = {0, 0, PSIMP_LIFT_PLANE_CONE};
    grid_part g;
    scene s;
    psimp_lift_input in;
    psimp_lift_labelling l;
    size_t i, cone = 0, gable = 0;
    test_seed(5);
    CHECK(grid_make(xs, 6, ys, 4, &g) == PSIMP_OK);
    scene_make(&s, box, 0.4, b, 1, 0.03);
    s.planes[2].nx = 0.0; s.planes[2].ny = 0.0; s.planes[2].nz = 1.0; s.planes[2].d = -14.0; /* the eave */
    s.plane_count = 3;
    for (i = 0; i < s.n; ++i) { /* the cone: foot radius 2.2 m at (15, 13) on its eave at 14 m */
        double dx = s.xyz[3 * i] - 15.0, dy = s.xyz[3 * i + 1] - 13.0, d = sqrt(dx * dx + dy * dy);
        if (d < 2.2) { s.xyz[3 * i + 2] = 14.0 + 9.0 * (1.0 - d / 2.2); s.labels[i] = 2; }
        if (s.xyz[3 * i] >= 13.5 && s.xyz[3 * i] < 16.5 && s.xyz[3 * i + 1] >= 10.5 && s.xyz[3 * i + 1] < 15.5) {
            cone += s.labels[i] == 2;
            gable += s.labels[i] == 1;
        }
    }
    CHECKM(cone > 2 * gable && gable > 0, "the middle cell: %zu cone points, %zu gable points", cone, gable);
    in = scene_input(&s, &g, facade);
    in.plane_flags = flags;
    CHECK(psimp_lift_label(&in, NULL, &l) == PSIMP_OK);
    /* row 1 (y 10.5 to 15.5) is faces 5 to 9; the tower's middle is face 7 (x 13.5 to 16.5) */
    CHECKM(l.face_label[7] == 3, "the tower's middle cell took label %u (the eave is 3, the gable 2)",
           (unsigned)l.face_label[7]);
    CHECKM(l.face_label[6] == 2 && l.face_label[8] == 2, "the gable's cells took labels %u and %u",
           (unsigned)l.face_label[6], (unsigned)l.face_label[8]);
    psimp_lift_labelling_free(&l);
    scene_free(&s);
    grid_free(&g);
}

int main(void)
{
    RUN(test_box_building);
    RUN(test_gabled);
    RUN(test_step_building);
    RUN(test_crossing_planes);
    RUN(test_refit_ridge);
    RUN(test_empty_strip);
    RUN(test_empty_cell);
    RUN(test_clumped_cell);
    RUN(test_pairwise_cap);
    RUN(test_duplicate_planes);
    RUN(test_options_and_utm);
    RUN(test_checker_broken);
    RUN(test_checker_bowtie);
    RUN(test_cityjson);
    RUN(test_touching_solids);
    RUN(test_saddles);
    RUN(test_twisted_roof);
    RUN(test_peaked_roof);
    RUN(test_cone_on_its_eave);
    RUN(test_determinism);
    RUN(test_faults_and_errors);
    return TEST_END();
}
