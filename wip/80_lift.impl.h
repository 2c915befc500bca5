/* =========================================================================
 * >>lift   Labelling cells with planes, the 2.5D mesh (paper section 7)    [impl]
 * =========================================================================
 * Work is in "local" coordinates: world minus the partition's frame centre, metres, so UTM
 * magnitudes never meet the plane arithmetic. Labelling: grid over face bounding boxes -> point
 * bins -> candidates -> sparse unaries (eq. 14) + metric pairwise (eq. 15) -> alpha-expansion.
 * Mesh: 3D vertices are (partition vertex, height) pairs, one per cluster of heights closer than
 * snap_z; crossings of two planes above an edge add a vertex on the edge. Same-label cells grow
 * into regions only while the region stays a disk, so each region is one simple polygon. Walls
 * are vertical pieces per edge, chained along a line through vertices where only those two
 * pieces meet; every vertical side lists all the vertex heights between its ends, so each mesh
 * edge is shared by exactly two faces. A last pass drops vertices of degree 2 that are collinear
 * in every face that uses them. */

/* ---- scratch blocks freed together: one cleanup path ---- */
#define PSIMP__LIFT_MAX_TMP 40
typedef struct psimp__lift_tmp {
    void *ctx;
    int n;
    void *ptr[PSIMP__LIFT_MAX_TMP];
    size_t bytes[PSIMP__LIFT_MAX_TMP];
} psimp__lift_tmp;

static void *psimp__lift_tmp_alloc(psimp__lift_tmp *t, size_t count, size_t elem, int zero)
{
    size_t bytes;
    void *p;
    if (t->n >= PSIMP__LIFT_MAX_TMP) return NULL;
    if (count == 0) count = 1;
    if (!psimp__size_mul(count, elem, &bytes)) return NULL;
    p = psimp__alloc(t->ctx, bytes);
    if (!p) return NULL;
    if (zero) memset(p, 0, bytes);
    t->ptr[t->n] = p;
    t->bytes[t->n] = bytes;
    t->n++;
    return p;
}
static void psimp__lift_tmp_free(psimp__lift_tmp *t)
{
    while (t->n > 0) {
        t->n--;
        psimp__free(t->ctx, t->ptr[t->n], t->bytes[t->n]);
    }
}
#define PSIMP__LIFT_TMP(t, T, count, zero) PSIMP__CAST(T *, psimp__lift_tmp_alloc((t), (count), sizeof(T), (zero)))

typedef struct psimp__lift_cfg {
    double eps, mu, floor, vnz, snap, gcell, cap;
    size_t min_in;
    int max_cycles;
} psimp__lift_cfg;

static void psimp__lift_config(const psimp_lift_options *o, psimp__lift_cfg *c)
{
    c->eps = (o && o->epsilon_z > 0.0) ? o->epsilon_z : 0.5;
    c->mu = (o && o->mu > 0.0) ? o->mu : 0.5;
    c->floor = (o && o->facade_floor > 0.0) ? o->facade_floor : 0.05;
    if (c->floor > 1.0) c->floor = 1.0;
    c->vnz = (o && o->vertical_nz > 0.0) ? o->vertical_nz : 0.3;
    c->snap = (o && o->snap_z > 0.0) ? o->snap_z : 0.02;
    c->gcell = (o && o->ground_cell > 0.0) ? o->ground_cell : 0.0;
    c->min_in = (o && o->min_inliers > 0) ? o->min_inliers : 3;
    c->max_cycles = (o && o->max_cycles > 0) ? o->max_cycles : 100;
    c->cap = (o && o->pairwise_cap != 0.0) ? o->pairwise_cap : 2.0 * c->eps;
    if (!(c->cap > 0.0)) c->cap = HUGE_VAL;
}

PSIMP_API psimp_lift_options psimp_lift_options_default(void)
{
    psimp_lift_options o;
    memset(&o, 0, sizeof o);
    return o;
}

PSIMP_API void psimp_lift_labelling_free(psimp_lift_labelling *l)
{
    void *ctx;
    if (!l) return;
    ctx = l->alloc_ctx;
    psimp__free(ctx, l->face_label, l->face_count * sizeof(psimp_index));
    psimp__free(ctx, l->face_building, l->face_count * sizeof(psimp_index));
    psimp__free(ctx, l->face_points, l->face_count * sizeof(size_t));
    psimp__free(ctx, l->label_abc, l->label_count * 3 * sizeof(double));
    psimp__free(ctx, l->label_usable, l->label_count);
    memset(l, 0, sizeof(*l));
    l->alloc_ctx = ctx;
}

static int psimp__lift_progress(const psimp_lift_options *o, double f)
{
    return (o && o->progress) ? o->progress(o->progress_user, "lift", f) : 0;
}

/* The half-edge after h in its face. */
static psimp_index psimp__lift_next(const psimp_partition *p, psimp_index h)
{
    const psimp_partition_face *f = &p->faces[p->halfedges[h].face];
    return (h + 1 < f->first + f->count) ? h + 1 : f->first;
}

/* Local coordinates (metres, origin at the frame centre) of partition vertex v. */
static void psimp__lift_vxy(const psimp_partition *p, psimp_index v, double *x, double *y)
{
    *x = p->frame.scale * p->vertices[v].x;
    *y = p->frame.scale * p->vertices[v].y;
}

static double psimp__lift_face_area(const psimp_partition *p, psimp_index f)
{
    const psimp_partition_face *fc = &p->faces[f];
    double a = 0.0, x0, y0, x1, y1;
    psimp_index k;
    for (k = 0; k < fc->count; ++k) {
        psimp__lift_vxy(p, p->halfedges[fc->first + k].origin, &x0, &y0);
        psimp__lift_vxy(p, p->halfedges[fc->first + (k + 1) % fc->count].origin, &x1, &y1);
        a += x0 * y1 - x1 * y0;
    }
    return 0.5 * a;
}

static double psimp__lift_h(const double *abc, double x, double y) { return abc[0] * x + abc[1] * y + abc[2]; }

/* Checks the partition's indices, so the rest can trust them. */
static psimp_result psimp__lift_check_partition(const psimp_partition *p)
{
    size_t f, h;
    if (!p || !(p->frame.scale > 0.0) || !psimp__isfinite(p->frame.scale)) return PSIMP_ERR_INVALID_ARGUMENT;
    if (p->face_count >= PSIMP_NONE || p->halfedge_count >= PSIMP_NONE || p->vertex_count >= PSIMP_NONE)
        return PSIMP_ERR_TOO_LARGE;
    if ((p->face_count && !p->faces) || (p->halfedge_count && !p->halfedges) || (p->vertex_count && !p->vertices))
        return PSIMP_ERR_INVALID_ARGUMENT;
    for (f = 0; f < p->face_count; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        if (fc->count < 3 || fc->first > p->halfedge_count || fc->count > p->halfedge_count - fc->first)
            return PSIMP_ERR_INVALID_ARGUMENT;
    }
    for (h = 0; h < p->halfedge_count; ++h) {
        const psimp_partition_halfedge *e = &p->halfedges[h];
        if (e->origin >= p->vertex_count || e->face >= p->face_count || e->line >= p->line_count ||
            (e->twin != PSIMP_NONE && e->twin >= p->halfedge_count))
            return PSIMP_ERR_INVALID_ARGUMENT;
        if (h < p->faces[e->face].first || h >= p->faces[e->face].first + p->faces[e->face].count)
            return PSIMP_ERR_INVALID_ARGUMENT;
        if (e->twin != PSIMP_NONE && p->halfedges[e->twin].twin != h) return PSIMP_ERR_INVALID_ARGUMENT;
    }
    return PSIMP_OK;
}

/* ---- point location: uniform grid of face ids over face bounding boxes ---- */
typedef struct psimp__lift_grid {
    size_t nx, ny;
    double x0, y0, inv;    /* normalized frame */
    size_t *off;           /* nx * ny + 1 */
    psimp_index *ids;
} psimp__lift_grid;

static void psimp__lift_face_bbox(const psimp_partition *p, psimp_index f, double bb[4])
{
    const psimp_partition_face *fc = &p->faces[f];
    psimp_index k;
    bb[0] = bb[1] = HUGE_VAL;
    bb[2] = bb[3] = -HUGE_VAL;
    for (k = 0; k < fc->count; ++k) {
        const psimp_partition_vertex *v = &p->vertices[p->halfedges[fc->first + k].origin];
        if (v->x < bb[0]) bb[0] = v->x;
        if (v->y < bb[1]) bb[1] = v->y;
        if (v->x > bb[2]) bb[2] = v->x;
        if (v->y > bb[3]) bb[3] = v->y;
    }
}

static void psimp__lift_grid_range(const psimp__lift_grid *g, const double bb[4], size_t r[4])
{
    double c[4];
    int i;
    c[0] = (bb[0] - g->x0) * g->inv; c[1] = (bb[1] - g->y0) * g->inv;
    c[2] = (bb[2] - g->x0) * g->inv; c[3] = (bb[3] - g->y0) * g->inv;
    for (i = 0; i < 4; ++i) {
        double lim = (double)((i & 1) ? g->ny - 1 : g->nx - 1);
        if (!(c[i] > 0.0)) c[i] = 0.0;
        if (c[i] > lim) c[i] = lim;
        r[i] = (size_t)c[i];
    }
}

static psimp_result psimp__lift_grid_build(psimp__lift_tmp *t, const psimp_partition *p, psimp__lift_grid *g)
{
    double lo[2] = {HUGE_VAL, HUGE_VAL}, hi[2] = {-HUGE_VAL, -HUGE_VAL}, size, bb[4];
    size_t v, f, n, cells, total = 0, x, y, r[4];
    size_t *fill;
    for (v = 0; v < p->vertex_count; ++v) {
        double px = p->vertices[v].x, py = p->vertices[v].y;
        if (!psimp__isfinite(px) || !psimp__isfinite(py)) return PSIMP_ERR_NONFINITE;
        if (px < lo[0]) lo[0] = px;
        if (py < lo[1]) lo[1] = py;
        if (px > hi[0]) hi[0] = px;
        if (py > hi[1]) hi[1] = py;
    }
    n = 2 * (size_t)sqrt((double)p->face_count) + 1; /* about 4 grid cells per face */
    if (n > 4096) n = 4096;
    size = (hi[0] - lo[0] > hi[1] - lo[1]) ? hi[0] - lo[0] : hi[1] - lo[1];
    if (!(size > 0.0)) size = 1.0;
    g->x0 = lo[0];
    g->y0 = lo[1];
    g->inv = (double)n / size;
    g->nx = (size_t)((hi[0] - lo[0]) * g->inv) + 1;
    g->ny = (size_t)((hi[1] - lo[1]) * g->inv) + 1;
    if (g->nx > n) g->nx = n;
    if (g->ny > n) g->ny = n;
    cells = g->nx * g->ny;
    g->off = PSIMP__LIFT_TMP(t, size_t, cells + 1, 1);
    fill = PSIMP__LIFT_TMP(t, size_t, cells, 1);
    if (!g->off || !fill) return PSIMP_ERR_OUT_OF_MEMORY;
    for (f = 0; f < p->face_count; ++f) {
        psimp__lift_face_bbox(p, (psimp_index)f, bb);
        psimp__lift_grid_range(g, bb, r);
        for (y = r[1]; y <= r[3]; ++y)
            for (x = r[0]; x <= r[2]; ++x) g->off[y * g->nx + x + 1]++;
    }
    for (x = 0; x < cells; ++x) { total += g->off[x + 1]; g->off[x + 1] = total; }
    g->ids = PSIMP__LIFT_TMP(t, psimp_index, total, 0);
    if (!g->ids) return PSIMP_ERR_OUT_OF_MEMORY;
    for (f = 0; f < p->face_count; ++f) {
        psimp__lift_face_bbox(p, (psimp_index)f, bb);
        psimp__lift_grid_range(g, bb, r);
        for (y = r[1]; y <= r[3]; ++y)
            for (x = r[0]; x <= r[2]; ++x) {
                size_t c = y * g->nx + x;
                g->ids[g->off[c] + fill[c]++] = (psimp_index)f;
            }
    }
    return PSIMP_OK;
}

/* Smallest signed distance (normalized units) of (u, v) to the sides of face f: >= 0 inside.
 * eq: 3 per half-edge, the side's inward unit normal and offset (precomputed). */
static double psimp__lift_face_margin(const psimp_partition *p, const double *eq, psimp_index f, double u, double v)
{
    const psimp_partition_face *fc = &p->faces[f];
    const double *e = eq + 3 * (size_t)fc->first;
    double m = HUGE_VAL;
    psimp_index k;
    for (k = 0; k < fc->count; ++k, e += 3) {
        double d = e[0] * u + e[1] * v + e[2];
        if (d < m) { m = d; if (m < -1e-9) return m; }
    }
    return m;
}

/* The face containing normalized (u, v), or PSIMP_NONE; points on a shared side go to the
 * lowest face index; gaps of rounding size (1e-12) go to the nearest face. *hint: the last face
 * found (points come in runs), tried first when the point is strictly inside it. */
static psimp_index psimp__lift_locate(const psimp_partition *p, const psimp__lift_grid *g, const double *eq,
                                      double u, double v, psimp_index *hint)
{
    double cx = (u - g->x0) * g->inv, cy = (v - g->y0) * g->inv, best = -1e-12;
    size_t ix, iy, c, k;
    psimp_index found = PSIMP_NONE;
    if (*hint != PSIMP_NONE && psimp__lift_face_margin(p, eq, *hint, u, v) > 1e-12) return *hint;
    if (!(cx >= 0.0) || !(cy >= 0.0)) return PSIMP_NONE;
    ix = (size_t)cx;
    iy = (size_t)cy;
    if (ix >= g->nx) ix = g->nx - 1;
    if (iy >= g->ny) iy = g->ny - 1;
    c = iy * g->nx + ix;
    for (k = g->off[c]; k < g->off[c + 1]; ++k) {
        double m = psimp__lift_face_margin(p, eq, g->ids[k], u, v);
        if (m >= 0.0) { if (m > 1e-12) *hint = g->ids[k]; return g->ids[k]; }
        if (m > best) { best = m; found = g->ids[k]; }
    }
    return found;
}

/* Side equations of every half-edge (see psimp__lift_face_margin). */
static double *psimp__lift_side_eqs(psimp__lift_tmp *t, const psimp_partition *p)
{
    double *eq = PSIMP__LIFT_TMP(t, double, 3 * p->halfedge_count, 0);
    size_t h;
    if (!eq) return NULL;
    for (h = 0; h < p->halfedge_count; ++h) {
        const psimp_partition_vertex *a = &p->vertices[p->halfedges[h].origin];
        const psimp_partition_vertex *b = &p->vertices[p->halfedges[psimp__lift_next(p, (psimp_index)h)].origin];
        double dx = b->x - a->x, dy = b->y - a->y, len = sqrt(dx * dx + dy * dy);
        if (!(len > 0.0)) { eq[3 * h] = eq[3 * h + 1] = 0.0; eq[3 * h + 2] = HUGE_VAL; continue; }
        eq[3 * h] = -dy / len;
        eq[3 * h + 1] = dx / len;
        eq[3 * h + 2] = -(eq[3 * h] * a->x + eq[3 * h + 1] * a->y);
    }
    return eq;
}

/* ---- ground: trimmed least-squares plane through the lowest points ---- */
typedef struct psimp__lift_ls { double sxx, sxy, syy, sx, sy, n, sxz, syz, sz; } psimp__lift_ls;
static void psimp__lift_ls_add(psimp__lift_ls *s, double x, double y, double z)
{
    s->sxx += x * x; s->sxy += x * y; s->syy += y * y; s->sx += x; s->sy += y; s->n += 1.0;
    s->sxz += x * z; s->syz += y * z; s->sz += z;
}
/* Fits z = a x + b y + c; a horizontal plane at the mean when the fit is singular or steeper
 * than max_slope. Returns 0 when there is no point. */
static int psimp__lift_ls_solve(const psimp__lift_ls *s, double max_slope, double abc[3])
{
    double mx, my, cxx, cxy, cyy, cxz, cyz, det;
    if (s->n < 1.0) return 0;
    mx = s->sx / s->n; my = s->sy / s->n;
    abc[0] = abc[1] = 0.0;
    abc[2] = s->sz / s->n;
    if (s->n < 3.0) return 1;
    cxx = s->sxx - s->n * mx * mx; cxy = s->sxy - s->n * mx * my; cyy = s->syy - s->n * my * my;
    cxz = s->sxz - mx * s->sz; cyz = s->syz - my * s->sz;
    det = cxx * cyy - cxy * cxy;
    if (!(fabs(det) > 1e-12 * (cxx * cyy + 1e-300))) return 1;
    abc[0] = (cxz * cyy - cyz * cxy) / det;
    abc[1] = (cyz * cxx - cxz * cxy) / det;
    if (!psimp__isfinite(abc[0]) || !psimp__isfinite(abc[1]) || abc[0] * abc[0] + abc[1] * abc[1] > max_slope * max_slope) {
        abc[0] = abc[1] = 0.0;
        return 1;
    }
    abc[2] = s->sz / s->n - abc[0] * mx - abc[1] * my;
    return 1;
}

static int psimp__lift_cmp_double(const void *a, const void *b, void *ctx)
{
    double x = *(const double *)a, y = *(const double *)b;
    (void)ctx;
    return (x > y) - (x < y);
}

#define PSIMP__LIFT_LOW 8 /* robust minimum of a ground cell: its 8th lowest point (outliers) */
static psimp_result psimp__lift_fit_ground(psimp__lift_tmp *t, const psimp_lift_input *in,
                                           const psimp__lift_cfg *cfg, double abc[3])
{
    const psimp_partition *p = in->partition;
    double ox = p->frame.cx, oy = p->frame.cy, x0 = p->box[0] - ox, y0 = p->box[1] - oy;
    double w = p->box[2] - p->box[0], h = p->box[3] - p->box[1], gc = cfg->gcell, *mz, *low, win;
    size_t nx, ny, i, c, m = 0, it, j, *lown;
    size_t *minima;
    psimp_result r;
    abc[0] = abc[1] = abc[2] = 0.0;
    if (in->point_count == 0) return PSIMP_OK;
    if (!(gc > 0.0)) gc = sqrt(w * w + h * h) / 16.0;
    if (!(gc >= 10.0)) gc = 10.0;
    nx = (size_t)(w / gc) + 1; ny = (size_t)(h / gc) + 1;
    if (nx > 256) nx = 256;
    if (ny > 256) ny = 256;
    minima = PSIMP__LIFT_TMP(t, size_t, nx * ny * PSIMP__LIFT_LOW, 0);
    low = PSIMP__LIFT_TMP(t, double, nx * ny * PSIMP__LIFT_LOW, 0);
    lown = PSIMP__LIFT_TMP(t, size_t, nx * ny, 1);
    mz = PSIMP__LIFT_TMP(t, double, nx * ny, 0);
    if (!minima || !low || !lown || !mz) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < in->point_count; ++i) { /* the PSIMP__LIFT_LOW lowest points of each cell */
        const double *q = in->xyz + 3 * i;
        double gx = (q[0] - ox - x0) / gc, gy = (q[1] - oy - y0) / gc, *L;
        size_t *I, n;
        if (!(gx >= 0.0 && gy >= 0.0 && gx < (double)nx && gy < (double)ny) || !psimp__isfinite(q[2])) continue;
        c = (size_t)gy * nx + (size_t)gx;
        L = low + c * PSIMP__LIFT_LOW;
        I = minima + c * PSIMP__LIFT_LOW;
        n = lown[c];
        if (n == PSIMP__LIFT_LOW && q[2] >= L[n - 1]) continue;
        if (n < PSIMP__LIFT_LOW) lown[c] = ++n;
        for (j = n - 1; j > 0 && L[j - 1] > q[2]; --j) { L[j] = L[j - 1]; I[j] = I[j - 1]; }
        L[j] = q[2];
        I[j] = i;
    }
    for (c = 0; c < nx * ny; ++c) {
        if (lown[c] < PSIMP__LIFT_LOW) { lown[c] = 0; continue; }
        minima[c] = minima[c * PSIMP__LIFT_LOW + PSIMP__LIFT_LOW - 1]; /* c <= c * LOW + LOW - 1 */
        mz[m++] = low[c * PSIMP__LIFT_LOW + PSIMP__LIFT_LOW - 1];
    }
    if (m == 0) return PSIMP_OK;
    if ((r = psimp__sort(t->ctx, mz, m, sizeof(double), psimp__lift_cmp_double, NULL)) != PSIMP_OK) return r;
    abc[2] = mz[m / 10];
    for (it = 0; it < 4; ++it) { /* minima within 1 m of the current plane */
        psimp__lift_ls s;
        memset(&s, 0, sizeof s);
        for (c = 0; c < nx * ny; ++c) {
            const double *q;
            if (lown[c] == 0) continue;
            q = in->xyz + 3 * minima[c];
            if (fabs(q[2] - psimp__lift_h(abc, q[0] - ox, q[1] - oy)) < 1.0)
                psimp__lift_ls_add(&s, q[0] - ox, q[1] - oy, q[2]);
        }
        if (!psimp__lift_ls_solve(&s, 0.2, abc)) break;
    }
    win = 0.5; /* then every point near it: the minima alone sit about 3 sigma low */
    for (it = 0; it < 3; ++it) {
        psimp__lift_ls s;
        double ss = 0.0, d;
        memset(&s, 0, sizeof s);
        for (i = 0; i < in->point_count; ++i) {
            const double *q = in->xyz + 3 * i;
            d = q[2] - psimp__lift_h(abc, q[0] - ox, q[1] - oy);
            if (fabs(d) < win) { psimp__lift_ls_add(&s, q[0] - ox, q[1] - oy, q[2]); ss += d * d; }
        }
        if (s.n < 3.0) break;
        win = 3.0 * sqrt(ss / s.n);
        if (win < 0.1) win = 0.1;
        if (win > 0.5) win = 0.5;
        psimp__lift_ls_solve(&s, 0.2, abc);
    }
    return PSIMP_OK;
}

/* ---- labelling ---- */
typedef struct psimp__lift_pair_user {
    double cap;          /* largest height difference counted */
    const double *abc;   /* 3 per label */
    const double *exy;   /* 4 per edge: local x1 y1 x2 y2 */
    const double *w;     /* mu * weight * length per edge */
} psimp__lift_pair_user;

static double psimp__lift_pairwise(void *user, psimp_index e, psimp_index lu, psimp_index lv)
{
    const psimp__lift_pair_user *u = PSIMP__CAST(const psimp__lift_pair_user *, user);
    const double *a = u->abc + 3 * (size_t)lu, *b = u->abc + 3 * (size_t)lv, *q = u->exy + 4 * (size_t)e;
    double d1 = fabs(psimp__lift_h(a, q[0], q[1]) - psimp__lift_h(b, q[0], q[1]));
    double d2 = fabs(psimp__lift_h(a, q[2], q[3]) - psimp__lift_h(b, q[2], q[3]));
    return u->w[e] * 0.5 * ((d1 < u->cap ? d1 : u->cap) + (d2 < u->cap ? d2 : u->cap));
}

/* p_e of the edge from (x1, y1) to (x2, y2) (world) on partition line `line`: mean facade
 * likelihood of the line's segments weighted by their overlap with the edge, or by their length
 * when none overlaps; 0.5 without information. */
static double psimp__lift_edge_facade(const psimp_lift_input *in, psimp_index line, double x1, double y1,
                                      double x2, double y2)
{
    const psimp_partition *p = in->partition;
    const psimp_partition_line *L = &p->lines[line];
    double dx = x2 - x1, dy = y2 - y1, len = sqrt(dx * dx + dy * dy), so = 0.0, sf = 0.0, sl = 0.0, slf = 0.0;
    psimp_index k;
    if (!in->segment_facade || L->segment_count == 0 || !(len > 0.0)) return 0.5;
    dx /= len; dy /= len;
    for (k = 0; k < L->segment_count; ++k) {
        size_t j = (size_t)L->segment_first + k, s;
        const psimp_segment2 *g;
        double t0, t1, lo, hi, f, sl_k;
        if (j >= p->line_segment_count) break;
        s = p->line_segments[j];
        if (s >= p->segment_count) continue;
        g = &p->segments[s];
        f = in->segment_facade[s];
        if (!(f >= 0.0)) f = 0.0;
        if (f > 1.0) f = 1.0;
        t0 = (g->x0 - x1) * dx + (g->y0 - y1) * dy;
        t1 = (g->x1 - x1) * dx + (g->y1 - y1) * dy;
        lo = t0 < t1 ? t0 : t1;
        hi = t0 < t1 ? t1 : t0;
        sl_k = hi - lo;
        sl += sl_k; slf += sl_k * f;
        if (lo < 0.0) lo = 0.0;
        if (hi > len) hi = len;
        if (hi > lo) { so += hi - lo; sf += (hi - lo) * f; }
    }
    if (so > 0.0) return sf / so;
    if (sl > 0.0) return slf / sl;
    return 0.5;
}

static void psimp__lift_sort_idx(psimp_index *a, size_t n)
{
    size_t i, j;
    for (i = 1; i < n; ++i) {
        psimp_index x = a[i];
        for (j = i; j > 0 && a[j - 1] > x; --j) a[j] = a[j - 1];
        a[j] = x;
    }
}

/* The labels a cell may take: planes with enough inliers in it or in an adjacent cell, plus the
 * ground. Writes them to out (NULL: count only) and returns how many. */
typedef struct psimp__lift_lab {
    const psimp_lift_input *in;
    const psimp__lift_cfg *cfg;
    const unsigned char *usable;
    const psimp_index *alias;
    size_t label_count;
    const size_t *pt_off;
    const psimp_index *pt_ids;
    const size_t *own_off;
    psimp_index *own;
    psimp_index *stamp, *cnt, *touched;
} psimp__lift_lab;

static size_t psimp__lift_own(psimp__lift_lab *s, psimp_index c, psimp_index *out)
{
    size_t i, nt = 0, no = 0, np = s->pt_off[c + 1] - s->pt_off[c];
    for (i = s->pt_off[c]; i < s->pt_off[c + 1]; ++i) {
        int32_t k = s->in->point_planes[s->pt_ids[i]];
        psimp_index lab;
        if (k < 0 || (size_t)k >= s->in->plane_count) continue;
        lab = s->alias[(psimp_index)k + 1];
        if (!s->usable[lab]) continue;
        if (s->stamp[lab] != c) { s->stamp[lab] = c; s->cnt[lab] = 0; s->touched[nt++] = lab; }
        s->cnt[lab]++;
    }
    for (i = 0; i < nt; ++i) {
        psimp_index lab = s->touched[i];
        if (s->cnt[lab] >= s->cfg->min_in || 2 * (size_t)s->cnt[lab] >= np) {
            if (out) out[no] = lab;
            no++;
        }
    }
    return no;
}

static size_t psimp__lift_candidates(psimp__lift_lab *s, const psimp_partition *p, psimp_index c,
                                     psimp_index mark, psimp_index *out)
{
    const psimp_partition_face *fc = &p->faces[c];
    size_t n = 0, i;
    psimp_index k;
    if (out) out[n] = 0;
    n++;
    if (!s->in->point_planes) {
        for (i = 1; i < s->label_count; ++i)
            if (s->usable[i]) { if (out) out[n] = (psimp_index)i; n++; }
        return n;
    }
    for (k = 0; k <= fc->count; ++k) {
        psimp_index g = c;
        if (k < fc->count) {
            psimp_index t = p->halfedges[fc->first + k].twin;
            if (t == PSIMP_NONE) continue;
            g = p->halfedges[t].face;
        }
        for (i = s->own_off[g]; i < s->own_off[g + 1]; ++i) {
            psimp_index lab = s->own[i];
            if (s->stamp[lab] == mark) continue;
            s->stamp[lab] = mark;
            if (out) out[n] = lab;
            n++;
        }
    }
    if (out) psimp__lift_sort_idx(out, n);
    return n;
}

/* Planes detected twice (one roof split into regions): slopes within 3 degrees and heights
 * within eps/4 at both inlier centroids. The later plane becomes an alias of the earlier one, so
 * one roof is one label (fewer facets). O(planes^2). */
static void psimp__lift_alias(size_t n, const psimp__lift_cfg *cfg, const double *abc, unsigned char *usable,
                              const size_t *num, const double *cxy, psimp_index *alias)
{
    size_t k, l;
    for (l = 0; l < n; ++l) {
        const double *b = abc + 3 * (l + 1);
        if (!usable[l + 1] || !num[l]) continue;
        for (k = 0; k < l; ++k) {
            const double *a = abc + 3 * (k + 1);
            if (!usable[k + 1] || !num[k] || fabs(a[0] - b[0]) + fabs(a[1] - b[1]) > 0.05) continue;
            if (fabs(psimp__lift_h(a, cxy[2 * l], cxy[2 * l + 1]) - psimp__lift_h(b, cxy[2 * l], cxy[2 * l + 1])) > 0.25 * cfg->eps ||
                fabs(psimp__lift_h(a, cxy[2 * k], cxy[2 * k + 1]) - psimp__lift_h(b, cxy[2 * k], cxy[2 * k + 1])) > 0.25 * cfg->eps)
                continue;
            alias[l + 1] = (psimp_index)(k + 1);
            usable[l + 1] = 0;
            break;
        }
    }
}

/* Label planes in local coordinates; marks vertical planes and planes that are the ground. */
static psimp_result psimp__lift_labels(const psimp_lift_input *in, const psimp__lift_cfg *cfg,
                                       const double gabc[3], double *abc, unsigned char *usable,
                                       psimp_index *alias, psimp__lift_tmp *t)
{
    double ox = in->partition->frame.cx, oy = in->partition->frame.cy;
    double *sum = NULL, *cxy = NULL;
    size_t *num = NULL, k, i;
    abc[0] = gabc[0]; abc[1] = gabc[1]; abc[2] = gabc[2];
    usable[0] = 1;
    for (k = 0; k <= in->plane_count; ++k) alias[k] = (psimp_index)k;
    if (in->point_planes && in->plane_count) {
        sum = PSIMP__LIFT_TMP(t, double, in->plane_count, 1);
        num = PSIMP__LIFT_TMP(t, size_t, in->plane_count, 1);
        cxy = PSIMP__LIFT_TMP(t, double, 2 * in->plane_count, 1);
        if (!sum || !num || !cxy) return PSIMP_ERR_OUT_OF_MEMORY;
        for (i = 0; i < in->point_count; ++i) {
            int32_t pl = in->point_planes[i];
            const double *q = in->xyz + 3 * i;
            if (pl < 0 || (size_t)pl >= in->plane_count) continue;
            sum[pl] += q[2] - psimp__lift_h(gabc, q[0] - ox, q[1] - oy);
            cxy[2 * pl] += q[0] - ox;
            cxy[2 * pl + 1] += q[1] - oy;
            num[pl]++;
        }
        for (k = 0; k < in->plane_count; ++k)
            if (num[k]) { cxy[2 * k] /= (double)num[k]; cxy[2 * k + 1] /= (double)num[k]; }
    }
    for (k = 0; k < in->plane_count; ++k) {
        const psimp_plane3 *pl = &in->planes[k];
        double *a = abc + 3 * (k + 1), n = sqrt(pl->nx * pl->nx + pl->ny * pl->ny + pl->nz * pl->nz), off;
        usable[k + 1] = 0;
        a[0] = a[1] = 0.0;
        a[2] = gabc[2];
        if (!psimp__isfinite(n) || !psimp__isfinite(pl->d)) return PSIMP_ERR_NONFINITE;
        if (!(n > 0.0) || fabs(pl->nz) < cfg->vnz * n) continue;
        a[0] = -pl->nx / pl->nz;
        a[1] = -pl->ny / pl->nz;
        a[2] = -(pl->nx * ox + pl->ny * oy + pl->d) / pl->nz;
        usable[k + 1] = 1;
        /* a near-horizontal plane within eps/2 of the ground (on its inliers) is the ground */
        if (fabs(a[0] - gabc[0]) < 0.05 && fabs(a[1] - gabc[1]) < 0.05) {
            off = (num && num[k]) ? sum[k] / (double)num[k] : a[2] - gabc[2];
            if (fabs(off) < 0.5 * cfg->eps) usable[k + 1] = 0;
        }
    }
    if (cxy) psimp__lift_alias(in->plane_count, cfg, abc, usable, num, cxy, alias);
    return PSIMP_OK;
}

/* Bins every point to its face: pt_off (face_count + 1) and pt_ids. */
static psimp_result psimp__lift_bin(psimp__lift_tmp *t, const psimp_lift_input *in, size_t **pt_off,
                                    psimp_index **pt_ids, size_t *assigned)
{
    const psimp_partition *p = in->partition;
    psimp__lift_grid g;
    psimp_index *face_of, f, hint = PSIMP_NONE;
    size_t i, *fill;
    double *eq;
    psimp_result r;
    memset(&g, 0, sizeof g);
    *assigned = 0;
    if ((r = psimp__lift_grid_build(t, p, &g)) != PSIMP_OK) return r;
    if (!(eq = psimp__lift_side_eqs(t, p))) return PSIMP_ERR_OUT_OF_MEMORY;
    face_of = PSIMP__LIFT_TMP(t, psimp_index, in->point_count, 0);
    *pt_off = PSIMP__LIFT_TMP(t, size_t, p->face_count + 1, 1);
    fill = PSIMP__LIFT_TMP(t, size_t, p->face_count, 1);
    if (!face_of || !*pt_off || !fill) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < in->point_count; ++i) {
        const double *q = in->xyz + 3 * i;
        if (!psimp__isfinite(q[0]) || !psimp__isfinite(q[1]) || !psimp__isfinite(q[2])) return PSIMP_ERR_NONFINITE;
        f = psimp__lift_locate(p, &g, eq, (q[0] - p->frame.cx) / p->frame.scale, (q[1] - p->frame.cy) / p->frame.scale,
                               &hint);
        face_of[i] = f;
        if (f != PSIMP_NONE) { (*pt_off)[f + 1]++; (*assigned)++; }
    }
    for (i = 0; i < p->face_count; ++i) (*pt_off)[i + 1] += (*pt_off)[i];
    *pt_ids = PSIMP__LIFT_TMP(t, psimp_index, *assigned, 0);
    if (!*pt_ids) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < in->point_count; ++i)
        if ((f = face_of[i]) != PSIMP_NONE) (*pt_ids)[(*pt_off)[f] + fill[f]++] = (psimp_index)i;
    return PSIMP_OK;
}

/* Sparse unaries: candidates of every cell and their eq. 14 costs. */
static psimp_result psimp__lift_unaries(psimp__lift_tmp *t, psimp__lift_lab *s, const double *abc,
                                        psimp_index **off_out, psimp_index **lab_out, double **cost_out,
                                        size_t *entries)
{
    const psimp_partition *p = s->in->partition;
    size_t F = p->face_count, c, i, n, total = 0, k;
    psimp_index *off, *lab;
    double *cost, ox = p->frame.cx, oy = p->frame.cy;
    size_t *own_off;
    if (s->in->point_planes) { /* own lists, two passes */
        size_t own_total = 0;
        own_off = PSIMP__LIFT_TMP(t, size_t, F + 1, 1);
        if (!own_off) return PSIMP_ERR_OUT_OF_MEMORY;
        for (c = 0; c < F; ++c) own_off[c + 1] = own_off[c] + psimp__lift_own(s, (psimp_index)c, NULL);
        own_total = own_off[F];
        s->own = PSIMP__LIFT_TMP(t, psimp_index, own_total, 0);
        if (!s->own) return PSIMP_ERR_OUT_OF_MEMORY;
        for (i = 0; i < s->label_count; ++i) s->stamp[i] = PSIMP_NONE;
        for (c = 0; c < F; ++c) psimp__lift_own(s, (psimp_index)c, s->own + own_off[c]);
        s->own_off = own_off;
    }
    off = PSIMP__LIFT_TMP(t, psimp_index, F + 1, 1);
    if (!off) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < s->label_count; ++i) s->stamp[i] = PSIMP_NONE;
    for (c = 0; c < F; ++c) {
        n = psimp__lift_candidates(s, p, (psimp_index)c, (psimp_index)c, NULL);
        total += n;
        if (total >= PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
        off[c + 1] = (psimp_index)total;
    }
    lab = PSIMP__LIFT_TMP(t, psimp_index, total, 0);
    cost = PSIMP__LIFT_TMP(t, double, total, 1);
    if (!lab || !cost) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < s->label_count; ++i) s->stamp[i] = PSIMP_NONE;
    for (c = 0; c < F; ++c) {
        size_t np = s->pt_off[c + 1] - s->pt_off[c];
        double area = fabs(psimp__lift_face_area(p, (psimp_index)c));
        psimp__lift_candidates(s, p, (psimp_index)c, (psimp_index)c, lab + off[c]);
        if (np == 0) continue; /* empty cell: 0 for every candidate, the smoothness decides */
        for (k = off[c]; k < off[c + 1]; ++k) {
            const double *a = abc + 3 * (size_t)lab[k];
            double sum = 0.0;
            for (i = s->pt_off[c]; i < s->pt_off[c + 1]; ++i) {
                const double *q = s->in->xyz + 3 * (size_t)s->pt_ids[i];
                double d = fabs(q[2] - psimp__lift_h(a, q[0] - ox, q[1] - oy));
                sum += d < s->cfg->eps ? d : s->cfg->eps;
            }
            cost[k] = area * sum / (double)np;
        }
    }
    *off_out = off;
    *lab_out = lab;
    *cost_out = cost;
    *entries = total;
    return PSIMP_OK;
}

/* Graph edges (one per twin pair), their eq. 15 weights and endpoints. */
static psimp_result psimp__lift_edges(psimp__lift_tmp *t, const psimp_lift_input *in, const psimp__lift_cfg *cfg,
                                      psimp_index **nodes_out, double **w_out, double **xy_out, size_t *count)
{
    const psimp_partition *p = in->partition;
    size_t h, E = 0, e = 0;
    psimp_index *nodes;
    double *w, *xy;
    for (h = 0; h < p->halfedge_count; ++h)
        if (p->halfedges[h].twin != PSIMP_NONE && p->halfedges[h].twin > h) E++;
    nodes = PSIMP__LIFT_TMP(t, psimp_index, 2 * E, 0);
    w = PSIMP__LIFT_TMP(t, double, E, 0);
    xy = PSIMP__LIFT_TMP(t, double, 4 * E, 0);
    if (!nodes || !w || !xy) return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < p->halfedge_count; ++h) {
        const psimp_partition_halfedge *he = &p->halfedges[h];
        double *q = xy + 4 * e, len, pe, wt;
        if (he->twin == PSIMP_NONE || he->twin < h) continue;
        nodes[2 * e] = he->face;
        nodes[2 * e + 1] = p->halfedges[he->twin].face;
        psimp__lift_vxy(p, he->origin, &q[0], &q[1]);
        psimp__lift_vxy(p, p->halfedges[he->twin].origin, &q[2], &q[3]);
        len = sqrt((q[2] - q[0]) * (q[2] - q[0]) + (q[3] - q[1]) * (q[3] - q[1]));
        pe = psimp__lift_edge_facade(in, he->line, q[0] + p->frame.cx, q[1] + p->frame.cy,
                                     q[2] + p->frame.cx, q[3] + p->frame.cy);
        wt = 1.0 - pe;
        if (wt < cfg->floor) wt = cfg->floor;
        w[e] = cfg->mu * wt * len;
        e++;
    }
    *nodes_out = nodes;
    *w_out = w;
    *xy_out = xy;
    *count = E;
    return PSIMP_OK;
}

/* Buildings: connected components of non-ground cells, numbered by their lowest face. */
static psimp_result psimp__lift_buildings(psimp__lift_tmp *t, const psimp_partition *p, psimp_lift_labelling *l)
{
    psimp_index *queue = PSIMP__LIFT_TMP(t, psimp_index, p->face_count, 0);
    size_t f, head, tail, b = 0;
    psimp_index k;
    if (!queue) return PSIMP_ERR_OUT_OF_MEMORY;
    for (f = 0; f < p->face_count; ++f) l->face_building[f] = PSIMP_NONE;
    for (f = 0; f < p->face_count; ++f) {
        if (l->face_label[f] == 0 || l->face_building[f] != PSIMP_NONE) continue;
        head = tail = 0;
        queue[tail++] = (psimp_index)f;
        l->face_building[f] = (psimp_index)b;
        while (head < tail) {
            const psimp_partition_face *fc = &p->faces[queue[head++]];
            for (k = 0; k < fc->count; ++k) {
                psimp_index tw = p->halfedges[fc->first + k].twin, g;
                if (tw == PSIMP_NONE) continue;
                g = p->halfedges[tw].face;
                if (l->face_label[g] == 0 || l->face_building[g] != PSIMP_NONE) continue;
                l->face_building[g] = (psimp_index)b;
                queue[tail++] = g;
            }
        }
        b++;
    }
    l->building_count = b;
    return PSIMP_OK;
}

static psimp_result psimp__lift_validate_input(const psimp_lift_input *in)
{
    psimp_result r;
    if (!in) return PSIMP_ERR_INVALID_ARGUMENT;
    if ((r = psimp__lift_check_partition(in->partition)) != PSIMP_OK) return r;
    if ((in->point_count && !in->xyz) || (in->plane_count && !in->planes)) return PSIMP_ERR_INVALID_ARGUMENT;
    if (in->point_count >= PSIMP_NONE || in->plane_count >= PSIMP_NONE - 1) return PSIMP_ERR_TOO_LARGE;
    if (in->partition->face_count >= PSIMP_NONE / 2) return PSIMP_ERR_TOO_LARGE;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_lift_label(const psimp_lift_input *in, const psimp_lift_options *opt,
                                        psimp_lift_labelling *out)
{
    psimp__lift_tmp t;
    psimp__lift_cfg cfg;
    psimp__lift_lab s;
    psimp__lift_pair_user pu;
    psimp_graphcut_problem prob;
    psimp_graphcut_options go;
    const psimp_partition *p;
    psimp_index *u_off = NULL, *u_lab = NULL, *e_nodes = NULL, *pt_ids = NULL, *alias = NULL;
    size_t *pt_off = NULL;
    double *u_cost = NULL, *e_w = NULL, *e_xy = NULL, gabc[3];
    size_t i, E = 0, L, F;
    psimp_result r;
    void *ctx = opt ? opt->alloc_ctx : NULL;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = ctx;
    if ((r = psimp__lift_validate_input(in)) != PSIMP_OK) return r;
    p = in->partition;
    F = p->face_count;
    L = in->plane_count + 1;
    psimp__lift_config(opt, &cfg);
    memset(&t, 0, sizeof t);
    t.ctx = ctx;
    memset(&s, 0, sizeof s);
    out->face_count = F;
    out->label_count = L;
    out->origin_x = p->frame.cx;
    out->origin_y = p->frame.cy;
    out->face_label = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, F, sizeof(psimp_index)));
    out->face_building = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, F, sizeof(psimp_index)));
    out->face_points = PSIMP__CAST(size_t *, psimp__alloc_array(ctx, F, sizeof(size_t)));
    out->label_abc = PSIMP__CAST(double *, psimp__alloc_array(ctx, L, 3 * sizeof(double)));
    out->label_usable = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, L, 1));
    if ((F && (!out->face_label || !out->face_building || !out->face_points)) || !out->label_abc || !out->label_usable) {
        r = PSIMP_ERR_OUT_OF_MEMORY;
        goto done;
    }
    if (psimp__lift_progress(opt, 0.0)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if (opt && opt->ground_mode == PSIMP_GROUND_FIXED) {
        if (!psimp__isfinite(opt->ground_z)) { r = PSIMP_ERR_NONFINITE; goto done; }
        gabc[0] = gabc[1] = 0.0;
        gabc[2] = opt->ground_z;
    } else if ((r = psimp__lift_fit_ground(&t, in, &cfg, gabc)) != PSIMP_OK) {
        goto done;
    }
    if (!(alias = PSIMP__LIFT_TMP(&t, psimp_index, L, 0))) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    if ((r = psimp__lift_labels(in, &cfg, gabc, out->label_abc, out->label_usable, alias, &t)) != PSIMP_OK) goto done;
    s.alias = alias;
    for (i = 0; i < L; ++i) out->usable_labels += out->label_usable[i];
    s.in = in; s.cfg = &cfg; s.usable = out->label_usable; s.label_count = L;
    if ((r = psimp__lift_bin(&t, in, &pt_off, &pt_ids, &out->assigned_points)) != PSIMP_OK) goto done;
    s.pt_off = pt_off;
    s.pt_ids = pt_ids;
    out->unassigned_points = in->point_count - out->assigned_points;
    for (i = 0; i < F; ++i) out->face_points[i] = s.pt_off[i + 1] - s.pt_off[i];
    if (psimp__lift_progress(opt, 0.3)) { r = PSIMP_ERR_CANCELLED; goto done; }
    s.stamp = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    s.cnt = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    s.touched = PSIMP__LIFT_TMP(&t, psimp_index, L, 0);
    if (!s.stamp || !s.cnt || !s.touched) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < L; ++i) s.stamp[i] = PSIMP_NONE;
    if ((r = psimp__lift_unaries(&t, &s, out->label_abc, &u_off, &u_lab, &u_cost, &out->candidate_entries)) != PSIMP_OK)
        goto done;
    if ((r = psimp__lift_edges(&t, in, &cfg, &e_nodes, &e_w, &e_xy, &E)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.5)) { r = PSIMP_ERR_CANCELLED; goto done; }
    memset(&prob, 0, sizeof prob);
    prob.node_count = F;
    prob.label_count = L;
    prob.edge_count = E;
    prob.unary_offsets = u_off;
    prob.unary_labels = u_lab;
    prob.unary_costs = u_cost;
    prob.unary_missing = HUGE_VAL;
    prob.edge_nodes = e_nodes;
    prob.edge_weights = e_w;
    pu.cap = cfg.cap; pu.abc = out->label_abc; pu.exy = e_xy; pu.w = e_w;
    prob.pairwise = psimp__lift_pairwise;
    prob.pairwise_user = &pu;
    go = psimp_graphcut_options_default();
    go.max_cycles = cfg.max_cycles;
    go.alloc_ctx = ctx;
    go.progress = opt ? opt->progress : NULL;
    go.progress_user = opt ? opt->progress_user : NULL;
    for (i = 0; i < F; ++i) out->face_label[i] = PSIMP_NONE;
    if (F > 0 &&
        (r = psimp_graphcut_expand(&prob, &go, out->face_label, &out->energy_before, &out->energy_after)) != PSIMP_OK)
        goto done;
    if ((r = psimp__lift_buildings(&t, p, out)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.7)) r = PSIMP_ERR_CANCELLED;
done:
    psimp__lift_tmp_free(&t);
    if (r != PSIMP_OK) psimp_lift_labelling_free(out);
    return r;
}

/* ---- the 2.5D mesh ---- */
typedef struct psimp__lift_station { psimp_index v, a, b; } psimp__lift_station; /* v: NONE at a crossing */
typedef struct psimp__lift_piece {
    psimp_index he, building;
    psimp__lift_station s[2];
    psimp_index link[2];   /* 2 * piece + end joined at s[i], or NONE */
} psimp__lift_piece;

typedef struct psimp__lift_mesher {
    const psimp_partition *p;
    const psimp_lift_labelling *l;
    psimp__lift_cfg cfg;
    void *ctx;
    psimp__lift_tmp t;
    size_t *vout_off; psimp_index *vout;  /* outgoing half-edges of each vertex */
    size_t *vz_off; psimp_index *vz_n, *vz_id; /* mesh vertices at each vertex, ascending z */
    psimp_index *vg;                      /* ground-height mesh vertex of each vertex, or NONE */
    psimp_index *he_vid;                  /* mesh vertex of (origin, label of the face) */
    psimp_index *cross;                   /* crossing vertex on the edge, or NONE */
    psimp_index *region_of, *rc, *out_b;  /* region growing scratch */
    double *pos; size_t pos_count, pos_cap;            /* 3 per mesh vertex, local */
    psimp_index *idx; size_t idx_count, idx_cap;       /* polygon vertex lists */
    psimp_index *pstart, *pgroup; size_t poly_count, poly_cap, pgroup_cap;
    psimp__lift_piece *pieces; size_t piece_count, piece_cap;
    size_t fallback;
    const char *note;
} psimp__lift_mesher;

static psimp_index psimp__lift_label_of(const psimp__lift_mesher *m, psimp_index f) { return m->l->face_label[f]; }
static const double *psimp__lift_abc(const psimp__lift_mesher *m, psimp_index lab) { return m->l->label_abc + 3 * (size_t)lab; }

static psimp_result psimp__lift_new_vertex(psimp__lift_mesher *m, double x, double y, double z, psimp_index *id)
{
    psimp_result r;
    if (m->pos_count >= PSIMP_NONE - 1) return PSIMP_ERR_TOO_LARGE;
    if ((r = psimp__grow(m->ctx, (void **)(void *)&m->pos, &m->pos_cap, 3 * (m->pos_count + 1), sizeof(double))) != PSIMP_OK)
        return r;
    m->pos[3 * m->pos_count] = x;
    m->pos[3 * m->pos_count + 1] = y;
    m->pos[3 * m->pos_count + 2] = z;
    *id = (psimp_index)m->pos_count++;
    return PSIMP_OK;
}

static psimp_result psimp__lift_poly_begin(psimp__lift_mesher *m, psimp_index group)
{
    psimp_result r;
    if ((r = PSIMP__GROW(m->ctx, m->pstart, m->poly_cap, m->poly_count + 1)) != PSIMP_OK) return r;
    if ((r = PSIMP__GROW(m->ctx, m->pgroup, m->pgroup_cap, m->poly_count + 1)) != PSIMP_OK) return r;
    m->pstart[m->poly_count] = (psimp_index)m->idx_count;
    m->pgroup[m->poly_count] = group;
    m->poly_count++;
    return PSIMP_OK;
}
/* Appends a vertex to the open polygon, skipping a repeat of the previous one. */
static psimp_result psimp__lift_poly_push(psimp__lift_mesher *m, psimp_index v)
{
    psimp_result r;
    if (v == PSIMP_NONE) return PSIMP_ERR_INTERNAL;
    if (m->idx_count > m->pstart[m->poly_count - 1] && m->idx[m->idx_count - 1] == v) return PSIMP_OK;
    if (m->idx_count >= PSIMP_NONE - 1) return PSIMP_ERR_TOO_LARGE;
    if ((r = PSIMP__GROW(m->ctx, m->idx, m->idx_cap, m->idx_count + 1)) != PSIMP_OK) return r;
    m->idx[m->idx_count++] = v;
    return PSIMP_OK;
}
/* Closes the open polygon: drops a wrap-around repeat; polygons under 3 vertices vanish. */
static void psimp__lift_poly_end(psimp__lift_mesher *m, int reverse)
{
    size_t s = m->pstart[m->poly_count - 1], n;
    while (m->idx_count - s > 1 && m->idx[m->idx_count - 1] == m->idx[s]) m->idx_count--;
    n = m->idx_count - s;
    if (n < 3) { m->idx_count = s; m->poly_count--; return; }
    if (reverse) {
        size_t i;
        for (i = 0; i < n / 2; ++i) {
            psimp_index x = m->idx[s + i];
            m->idx[s + i] = m->idx[s + n - 1 - i];
            m->idx[s + n - 1 - i] = x;
        }
    }
}

/* Group ids: 0 the ground cells, 3 b + 1 + (kind - 1) for building b. */
static psimp_index psimp__lift_group(psimp_index building, int kind)
{
    return building == PSIMP_NONE ? 0 : 3 * building + (psimp_index)kind;
}

typedef struct psimp__lift_zent { double z; psimp_index he; } psimp__lift_zent; /* he NONE: ground */

/* Mesh vertices at every partition vertex: one per cluster of heights within snap_z. */
static psimp_result psimp__lift_vertices(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t v, i, j, n, c0, V = p->vertex_count, H = p->halfedge_count;
    psimp__lift_zent ent[64];
    psimp__lift_zent *e = ent, *heap = NULL;
    size_t heap_n = 0;
    psimp_result r = PSIMP_OK;
    for (v = 0; v < V && r == PSIMP_OK; ++v) {
        size_t deg = m->vout_off[v + 1] - m->vout_off[v];
        double x, y;
        int building = 0;
        psimp__lift_vxy(p, (psimp_index)v, &x, &y);
        if (deg + 1 > 64 && deg + 1 > heap_n) {
            psimp__free(m->ctx, heap, heap_n * sizeof(*heap));
            heap_n = deg + 1;
            heap = PSIMP__CAST(psimp__lift_zent *, psimp__alloc_array(m->ctx, heap_n, sizeof(*heap)));
            if (!heap) { heap_n = 0; r = PSIMP_ERR_OUT_OF_MEMORY; break; }
        }
        e = deg + 1 > 64 ? heap : ent;
        n = 0;
        for (i = m->vout_off[v]; i < m->vout_off[v + 1]; ++i) {
            psimp_index h = m->vout[i], lab = psimp__lift_label_of(m, p->halfedges[h].face);
            e[n].z = psimp__lift_h(psimp__lift_abc(m, lab), x, y);
            e[n].he = h;
            if (lab != 0) building = 1;
            n++;
        }
        if (building) { e[n].z = psimp__lift_h(psimp__lift_abc(m, 0), x, y); e[n].he = PSIMP_NONE; n++; }
        for (i = 1; i < n; ++i) { /* insertion sort by z, then half-edge */
            psimp__lift_zent k = e[i];
            for (j = i; j > 0 && (e[j - 1].z > k.z || (e[j - 1].z == k.z && e[j - 1].he > k.he)); --j) e[j] = e[j - 1];
            e[j] = k;
        }
        m->vz_n[v] = 0;
        m->vg[v] = PSIMP_NONE;
        for (c0 = 0; c0 < n && r == PSIMP_OK; c0 = j) {
            psimp_index id;
            for (j = c0; j < n && e[j].z - e[c0].z <= m->cfg.snap; ++j) {}
            /* midrange: no plane of the cluster moves by more than snap_z / 2 */
            if ((r = psimp__lift_new_vertex(m, x, y, 0.5 * (e[c0].z + e[j - 1].z), &id)) != PSIMP_OK) break;
            m->vz_id[m->vz_off[v] + m->vz_n[v]++] = id;
            for (i = c0; i < j; ++i) {
                if (e[i].he == PSIMP_NONE) { m->vg[v] = id; continue; }
                m->he_vid[e[i].he] = id;
                if (psimp__lift_label_of(m, p->halfedges[e[i].he].face) == 0) m->vg[v] = id;
            }
        }
    }
    psimp__free(m->ctx, heap, heap_n * sizeof(*heap));
    (void)H;
    return r;
}

/* Sides of the edge of half-edge h: left label k, right label l (0 outside the box) and the mesh
 * vertices at its ends a, b. */
static void psimp__lift_sides(const psimp__lift_mesher *m, psimp_index h, psimp_index *k, psimp_index *l,
                              psimp__lift_station *sa, psimp__lift_station *sb)
{
    const psimp_partition *p = m->p;
    psimp_index nx = psimp__lift_next(p, h), tw = p->halfedges[h].twin;
    *k = psimp__lift_label_of(m, p->halfedges[h].face);
    sa->v = p->halfedges[h].origin;
    sb->v = p->halfedges[nx].origin;
    sa->a = m->he_vid[h];
    sb->a = m->he_vid[nx];
    if (tw != PSIMP_NONE) {
        *l = psimp__lift_label_of(m, p->halfedges[tw].face);
        sa->b = m->he_vid[psimp__lift_next(p, tw)];
        sb->b = m->he_vid[tw];
    } else {
        *l = 0;
        sa->b = m->vg[sa->v];
        sb->b = m->vg[sb->v];
    }
}

/* Crossing vertices where the two planes of an edge cross above its interior. */
static psimp_result psimp__lift_crossings(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t h;
    psimp_result r;
    for (h = 0; h < p->halfedge_count; ++h) m->cross[h] = PSIMP_NONE;
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_index k, l, tw = p->halfedges[h].twin, id;
        psimp__lift_station sa, sb;
        double xa, ya, xb, yb, da, db, tt, x, y;
        if (tw != PSIMP_NONE && tw < h) continue;
        psimp__lift_sides(m, (psimp_index)h, &k, &l, &sa, &sb);
        if (k == l || sa.a == sa.b || sb.a == sb.b) continue;
        psimp__lift_vxy(p, sa.v, &xa, &ya);
        psimp__lift_vxy(p, sb.v, &xb, &yb);
        da = psimp__lift_h(psimp__lift_abc(m, k), xa, ya) - psimp__lift_h(psimp__lift_abc(m, l), xa, ya);
        db = psimp__lift_h(psimp__lift_abc(m, k), xb, yb) - psimp__lift_h(psimp__lift_abc(m, l), xb, yb);
        if (!(da * db < 0.0)) continue;
        tt = da / (da - db);
        x = xa + tt * (xb - xa);
        y = ya + tt * (yb - ya);
        if ((r = psimp__lift_new_vertex(m, x, y, psimp__lift_h(psimp__lift_abc(m, k), x, y), &id)) != PSIMP_OK) return r;
        m->cross[h] = id;
        if (tw != PSIMP_NONE) m->cross[tw] = id;
    }
    return PSIMP_OK;
}

/* Region key of face f: its label (roofs and ground) or its building (footprints). */
static psimp_index psimp__lift_key(const psimp__lift_mesher *m, psimp_index f, int bottoms, int ground_on)
{
    psimp_index lab;
    if (bottoms) return m->l->face_building[f];
    lab = psimp__lift_label_of(m, f);
    return (lab == 0 && !ground_on) ? PSIMP_NONE : lab;
}

/* 1 when region r (a disk) stays a disk with face g added: the vertices of g already in r form
 * one run of g's cycle, not all of it, and the sides inside that run are all shared with r. */
static int psimp__lift_disk_ok(const psimp__lift_mesher *m, psimp_index g, psimp_index r)
{
    const psimp_partition *p = m->p;
    const psimp_partition_face *fc = &p->faces[g];
    psimp_index k, n = fc->count, runs = 0, in_count = 0, shared = 0;
    for (k = 0; k < n; ++k) {
        psimp_index h = fc->first + k, hn = fc->first + (k + 1) % n, hp = fc->first + (k + n - 1) % n;
        int in = m->rc[p->halfedges[h].origin] > 0, in_prev = m->rc[p->halfedges[hp].origin] > 0;
        int in_next = m->rc[p->halfedges[hn].origin] > 0;
        psimp_index tw = p->halfedges[h].twin;
        int sh = tw != PSIMP_NONE && m->region_of[p->halfedges[tw].face] == r;
        if (in) in_count++;
        if (in && !in_prev) runs++;
        if (sh) shared++;
        if (in && in_next && !sh) return 0;
    }
    return shared > 0 && runs == 1 && in_count < n;
}

static void psimp__lift_region_add(psimp__lift_mesher *m, psimp_index f, psimp_index r, int delta)
{
    const psimp_partition_face *fc = &m->p->faces[f];
    psimp_index k;
    if (delta > 0) m->region_of[f] = r;
    for (k = 0; k < fc->count; ++k) {
        psimp_index v = m->p->halfedges[fc->first + k].origin;
        m->rc[v] = (psimp_index)((int)m->rc[v] + delta);
    }
}

/* Appends the part of a region's boundary that half-edge h contributes. */
static psimp_result psimp__lift_emit_he(psimp__lift_mesher *m, psimp_index h, int bottoms)
{
    const psimp_partition *p = m->p;
    psimp_result r;
    psimp_index tw = p->halfedges[h].twin;
    if (bottoms) {
        if ((r = psimp__lift_poly_push(m, m->vg[p->halfedges[h].origin])) != PSIMP_OK) return r;
        if (m->cross[h] != PSIMP_NONE && (tw == PSIMP_NONE || psimp__lift_label_of(m, p->halfedges[tw].face) == 0))
            return psimp__lift_poly_push(m, m->cross[h]);
        return PSIMP_OK;
    }
    if ((r = psimp__lift_poly_push(m, m->he_vid[h])) != PSIMP_OK) return r;
    if (m->cross[h] != PSIMP_NONE) return psimp__lift_poly_push(m, m->cross[h]);
    return PSIMP_OK;
}

static psimp_index psimp__lift_region_group(const psimp__lift_mesher *m, psimp_index f, int bottoms)
{
    if (bottoms) return psimp__lift_group(m->l->face_building[f], PSIMP_SURFACE_GROUND);
    if (psimp__lift_label_of(m, f) == 0) return 0;
    return psimp__lift_group(m->l->face_building[f], PSIMP_SURFACE_ROOF);
}

/* Emits the region members[0..n) as one polygon, or cell by cell when its boundary is not one
 * loop. */
static psimp_result psimp__lift_region_emit(psimp__lift_mesher *m, const psimp_index *members, size_t n,
                                            psimp_index rid, int bottoms, psimp_index *bnd)
{
    const psimp_partition *p = m->p;
    size_t i, nb = 0, steps = 0;
    psimp_index k, h, start;
    psimp_result r = PSIMP_OK;
    int ok = 1;
    for (i = 0; i < n; ++i) {
        const psimp_partition_face *fc = &p->faces[members[i]];
        for (k = 0; k < fc->count; ++k) {
            psimp_index e = fc->first + k, tw = p->halfedges[e].twin, o = p->halfedges[e].origin;
            if (tw != PSIMP_NONE && m->region_of[p->halfedges[tw].face] == rid) continue;
            if (m->out_b[o] != PSIMP_NONE) ok = 0;
            else m->out_b[o] = e;
            bnd[nb++] = e;
        }
    }
    if (ok && nb >= 3) {
        start = h = bnd[0];
        if ((r = psimp__lift_poly_begin(m, psimp__lift_region_group(m, members[0], bottoms))) != PSIMP_OK) goto reset;
        do {
            if ((r = psimp__lift_emit_he(m, h, bottoms)) != PSIMP_OK) goto reset;
            h = m->out_b[p->halfedges[psimp__lift_next(p, h)].origin];
            steps++;
        } while (h != start && h != PSIMP_NONE && steps <= nb);
        if (h == start && steps == nb) {
            psimp__lift_poly_end(m, bottoms);
        } else { /* several loops: undo, then cell by cell */
            m->idx_count = m->pstart[--m->poly_count];
            ok = 0;
        }
    } else {
        ok = 0;
    }
    if (!ok) {
        if (m->fallback++ == 0) m->note = "a merged region had several boundary loops; its cells were emitted one by one";
        for (i = 0; i < n && r == PSIMP_OK; ++i) {
            const psimp_partition_face *fc = &p->faces[members[i]];
            if ((r = psimp__lift_poly_begin(m, psimp__lift_region_group(m, members[i], bottoms))) != PSIMP_OK) break;
            for (k = 0; k < fc->count && r == PSIMP_OK; ++k) r = psimp__lift_emit_he(m, fc->first + k, bottoms);
            if (r == PSIMP_OK) psimp__lift_poly_end(m, bottoms);
        }
    }
reset:
    for (i = 0; i < nb; ++i) m->out_b[p->halfedges[bnd[i]].origin] = PSIMP_NONE;
    return r;
}

/* Grows disk regions of equal key in face order and emits each as a polygon. */
static psimp_result psimp__lift_regions(psimp__lift_mesher *m, int bottoms, int ground_on, psimp_index *members,
                                        psimp_index *bnd)
{
    const psimp_partition *p = m->p;
    size_t f0, head, tail, i, F = p->face_count;
    psimp_index k;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < F; ++i) m->region_of[i] = PSIMP_NONE;
    for (f0 = 0; f0 < F && r == PSIMP_OK; ++f0) {
        psimp_index key = psimp__lift_key(m, (psimp_index)f0, bottoms, ground_on), rid = (psimp_index)f0;
        if (key == PSIMP_NONE || m->region_of[f0] != PSIMP_NONE) continue;
        members[0] = rid;
        head = 0;
        tail = 1;
        psimp__lift_region_add(m, rid, rid, 1);
        while (head < tail) {
            const psimp_partition_face *fc = &p->faces[members[head++]];
            for (k = 0; k < fc->count; ++k) {
                psimp_index tw = p->halfedges[fc->first + k].twin, g;
                if (tw == PSIMP_NONE) continue;
                g = p->halfedges[tw].face;
                if (m->region_of[g] != PSIMP_NONE || psimp__lift_key(m, g, bottoms, ground_on) != key) continue;
                if (!psimp__lift_disk_ok(m, g, rid)) continue;
                psimp__lift_region_add(m, g, rid, 1);
                members[tail++] = g;
            }
        }
        r = psimp__lift_region_emit(m, members, tail, rid, bottoms, bnd);
        for (i = 0; i < tail; ++i) psimp__lift_region_add(m, members[i], rid, -1);
    }
    return r;
}

static psimp_result psimp__lift_add_piece(psimp__lift_mesher *m, psimp_index h, psimp_index building,
                                          psimp__lift_station s0, psimp__lift_station s1)
{
    psimp__lift_piece *pc;
    psimp_result r;
    if (s0.a == s0.b && s1.a == s1.b) return PSIMP_OK; /* no height difference */
    if (m->piece_count >= PSIMP_NONE / 2 - 1) return PSIMP_ERR_TOO_LARGE;
    if ((r = PSIMP__GROW(m->ctx, m->pieces, m->piece_cap, m->piece_count + 1)) != PSIMP_OK) return r;
    pc = &m->pieces[m->piece_count++];
    pc->he = h;
    pc->building = building;
    pc->s[0] = s0;
    pc->s[1] = s1;
    pc->link[0] = pc->link[1] = PSIMP_NONE;
    return PSIMP_OK;
}

/* Wall pieces: one per edge with a height difference, two when the planes cross above it. */
static psimp_result psimp__lift_pieces(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t h;
    psimp_result r = PSIMP_OK;
    for (h = 0; h < p->halfedge_count && r == PSIMP_OK; ++h) {
        psimp_index k, l, tw = p->halfedges[h].twin, b;
        psimp__lift_station sa, sb, sc;
        if (tw != PSIMP_NONE && tw < h) continue;
        psimp__lift_sides(m, (psimp_index)h, &k, &l, &sa, &sb);
        if (k == l) continue;
        b = k != 0 ? m->l->face_building[p->halfedges[h].face] : m->l->face_building[p->halfedges[tw].face];
        if (m->cross[h] == PSIMP_NONE) {
            r = psimp__lift_add_piece(m, (psimp_index)h, b, sa, sb);
        } else {
            sc.v = PSIMP_NONE;
            sc.a = sc.b = m->cross[h];
            r = psimp__lift_add_piece(m, (psimp_index)h, b, sa, sc);
            if (r == PSIMP_OK) r = psimp__lift_add_piece(m, (psimp_index)h, b, sc, sb);
        }
    }
    return r;
}

/* Joins two pieces at vertex v when they are the only pieces with a vertical side there, lie on
 * one line and have the same vertical side: their union is one planar wall polygon. */
static psimp_result psimp__lift_link_pieces(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t V = p->vertex_count, i;
    int e;
    psimp_index *cnt = m->rc, *first = m->out_b; /* region scratch, restored below */
    psimp_index *sec = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 0);
    if (!sec) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < V; ++i) { cnt[i] = 0; first[i] = sec[i] = PSIMP_NONE; }
    for (i = 0; i < m->piece_count; ++i)
        for (e = 0; e < 2; ++e) {
            const psimp__lift_station *s = &m->pieces[i].s[e];
            if (s->v == PSIMP_NONE || s->a == s->b) continue;
            if (cnt[s->v] == 0) first[s->v] = (psimp_index)(2 * i + (size_t)e);
            else if (cnt[s->v] == 1) sec[s->v] = (psimp_index)(2 * i + (size_t)e);
            if (cnt[s->v] < 3) cnt[s->v]++;
        }
    for (i = 0; i < V; ++i) {
        psimp__lift_piece *P, *Q;
        const psimp__lift_station *sp, *sq;
        int ep, eq, same_dir;
        if (cnt[i] != 2) continue;
        P = &m->pieces[first[i] / 2]; ep = (int)(first[i] % 2);
        Q = &m->pieces[sec[i] / 2]; eq = (int)(sec[i] % 2);
        if (P == Q || p->halfedges[P->he].line != p->halfedges[Q->he].line) continue;
        sp = &P->s[ep]; sq = &Q->s[eq];
        same_dir = ep != eq; /* one ends at v, the other starts there */
        if (same_dir ? (sp->a != sq->a || sp->b != sq->b) : (sp->a != sq->b || sp->b != sq->a)) continue;
        P->link[ep] = sec[i];
        Q->link[eq] = first[i];
    }
    for (i = 0; i < V; ++i) { m->rc[i] = 0; m->out_b[i] = PSIMP_NONE; }
    return PSIMP_OK;
}

/* Pushes the mesh vertices at partition vertex v strictly between heights of ids lo and hi, in
 * the order from lo to hi. */
static psimp_result psimp__lift_vertical(psimp__lift_mesher *m, psimp_index v, psimp_index from, psimp_index to)
{
    const psimp_index *ids;
    size_t n, i, a, b;
    psimp_result r = PSIMP_OK;
    if (v == PSIMP_NONE || from == to) return PSIMP_OK;
    ids = m->vz_id + m->vz_off[v];
    n = m->vz_n[v];
    a = b = n;
    for (i = 0; i < n; ++i) {
        if (ids[i] == from) a = i;
        if (ids[i] == to) b = i;
    }
    if (a == n || b == n) return PSIMP_OK;
    if (a < b) for (i = a + 1; i < b && r == PSIMP_OK; ++i) r = psimp__lift_poly_push(m, ids[i]);
    else for (i = a; i > b + 1 && r == PSIMP_OK; --i) r = psimp__lift_poly_push(m, ids[i - 1]);
    return r;
}

/* Emits the chained wall polygons. st: scratch of piece_count + 1 stations. */
static psimp_result psimp__lift_walls(psimp__lift_mesher *m)
{
    size_t i, n, j, pass;
    psimp_result r = PSIMP_OK;
    unsigned char *seen = PSIMP__LIFT_TMP(&m->t, unsigned char, m->piece_count, 1);
    psimp__lift_station *st = PSIMP__LIFT_TMP(&m->t, psimp__lift_station, m->piece_count + 1, 0);
    if (!seen || !st) return PSIMP_ERR_OUT_OF_MEMORY;
    for (pass = 0; pass < 2; ++pass) /* chain ends first, then whatever is left (cycles) */
    for (i = 0; i < m->piece_count && r == PSIMP_OK; ++i) {
        size_t cur = i;
        int e, hi_left = 1;
        psimp_index building = m->pieces[i].building;
        if (seen[i]) continue;
        if (pass == 0 && m->pieces[i].link[0] != PSIMP_NONE && m->pieces[i].link[1] != PSIMP_NONE) continue;
        e = m->pieces[i].link[0] == PSIMP_NONE ? 0 : (m->pieces[i].link[1] == PSIMP_NONE ? 1 : 0);
        n = 0;
        for (;;) { /* walk the chain from end e of piece cur */
            const psimp__lift_piece *P = &m->pieces[cur];
            psimp__lift_station s;
            psimp_index nx;
            seen[cur] = 1;
            if (n == 0) { s = P->s[e]; if (e) { s.a = P->s[e].b; s.b = P->s[e].a; } st[n++] = s; }
            s = P->s[1 - e];
            if (e) { s.a = P->s[1 - e].b; s.b = P->s[1 - e].a; }
            st[n++] = s;
            nx = P->link[1 - e];
            if (nx == PSIMP_NONE || seen[nx / 2] || n > m->piece_count) break;
            cur = nx / 2;
            e = (int)(nx % 2);
        }
        for (j = 0; j < n; ++j)
            if (st[j].a != st[j].b) { hi_left = m->pos[3 * (size_t)st[j].a + 2] > m->pos[3 * (size_t)st[j].b + 2]; break; }
        if (!hi_left) { /* walk it the other way: the higher side is then on the left */
            for (j = 0; j < n / 2; ++j) { psimp__lift_station x = st[j]; st[j] = st[n - 1 - j]; st[n - 1 - j] = x; }
            for (j = 0; j < n; ++j) { psimp_index x = st[j].a; st[j].a = st[j].b; st[j].b = x; }
        }
        /* outward normal to the right, towards the lower side: bottom forward, top back */
        if ((r = psimp__lift_poly_begin(m, psimp__lift_group(building, PSIMP_SURFACE_WALL))) != PSIMP_OK) break;
        for (j = 0; j < n && r == PSIMP_OK; ++j) r = psimp__lift_poly_push(m, st[j].b);
        if (r == PSIMP_OK) r = psimp__lift_vertical(m, st[n - 1].v, st[n - 1].b, st[n - 1].a);
        for (j = n; j > 0 && r == PSIMP_OK; --j) r = psimp__lift_poly_push(m, st[j - 1].a);
        if (r == PSIMP_OK) r = psimp__lift_vertical(m, st[0].v, st[0].a, st[0].b);
        if (r == PSIMP_OK) psimp__lift_poly_end(m, 0);
    }
    return r;
}

static int psimp__lift_cmp_u64(const void *a, const void *b, void *ctx)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    (void)ctx;
    return (x > y) - (x < y);
}

/* 1 when u lies on the segment a-b (3D) within 1e-6 m, strictly between its ends. */
static int psimp__lift_collinear(const double *a, const double *u, const double *b)
{
    double e[3], w[3], c[3], ee, we;
    int i;
    for (i = 0; i < 3; ++i) { e[i] = b[i] - a[i]; w[i] = u[i] - a[i]; }
    c[0] = e[1] * w[2] - e[2] * w[1];
    c[1] = e[2] * w[0] - e[0] * w[2];
    c[2] = e[0] * w[1] - e[1] * w[0];
    ee = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    we = e[0] * w[0] + e[1] * w[1] + e[2] * w[2];
    if (!(ee > 0.0) || !(we > 0.0) || !(we < ee)) return 0;
    return c[0] * c[0] + c[1] * c[1] + c[2] * c[2] <= 1e-12 * ee;
}

static void psimp__lift_group_name(char *dst, psimp_index building, int kind)
{
    static const char *const kinds[4] = {"", "roof", "wall", "ground"};
    char digits[16];
    size_t n = 0, k = 0;
    psimp_index b = building;
    if (building == PSIMP_NONE) { memcpy(dst, "ground", 7); return; }
    do { digits[n++] = (char)('0' + b % 10); b /= 10; } while (b && n < sizeof digits);
    memcpy(dst, "building_", 9); k = 9;
    while (n) dst[k++] = digits[--n];
    dst[k++] = '_';
    memcpy(dst + k, kinds[kind], strlen(kinds[kind]) + 1);
}

static int psimp__lift_cmp_x(const void *a, const void *b, void *ctx)
{
    const double *pos = PSIMP__CAST(const double *, ctx);
    psimp_index i = *(const psimp_index *)a, j = *(const psimp_index *)b;
    double x = pos[3 * (size_t)i], y = pos[3 * (size_t)j];
    if (x != y) return x < y ? -1 : 1;
    return (i > j) - (i < j);
}

/* Squared norm of the Newell vector (4 area^2) of a polygon of mesh vertices. */
static double psimp__lift_poly_area2(const psimp__lift_mesher *m, const psimp_index *ids, size_t n)
{
    double N[3] = {0.0, 0.0, 0.0};
    const double *o = m->pos + 3 * (size_t)ids[0];
    size_t i;
    for (i = 0; i < n; ++i) {
        const double *p = m->pos + 3 * (size_t)ids[i], *q = m->pos + 3 * (size_t)ids[(i + 1) % n];
        N[0] += (p[1] - q[1]) * (p[2] - o[2] + q[2] - o[2]);
        N[1] += (p[2] - q[2]) * (p[0] - o[0] + q[0] - o[0]);
        N[2] += (p[0] - q[0]) * (p[1] - o[1] + q[1] - o[1]);
    }
    return N[0] * N[0] + N[1] * N[1] + N[2] * N[2];
}

/* Welds mesh vertices closer than 1e-6 m (partitions may hold vertices that close: a zero-length
 * side), then cleans every polygon: no repeated neighbours, no spikes a-b-a, at least 3 corners.
 * Polygons are rewritten in place. */
static psimp_result psimp__lift_weld(psimp__lift_mesher *m)
{
    size_t V = m->pos_count, i, j, P = m->poly_count, nf = 0, ni = 0;
    const double tol = 1e-6;
    psimp_index *ord = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 0), *rep = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 0);
    psimp_result r;
    if (!ord || !rep) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < V; ++i) { ord[i] = (psimp_index)i; rep[i] = (psimp_index)i; }
    if ((r = psimp__sort(m->ctx, ord, V, sizeof(psimp_index), psimp__lift_cmp_x, m->pos)) != PSIMP_OK) return r;
    for (i = 0; i < V; ++i) {
        const double *a = m->pos + 3 * (size_t)ord[i];
        for (j = i + 1; j < V && m->pos[3 * (size_t)ord[j]] - a[0] <= tol; ++j) {
            const double *b = m->pos + 3 * (size_t)ord[j];
            if (rep[ord[j]] != ord[j] || fabs(b[1] - a[1]) > tol || fabs(b[2] - a[2]) > tol) continue;
            rep[ord[j]] = rep[ord[i]];
        }
    }
    /* clean every polygon (this also drops polygons collapsed without any weld) */
    m->pstart[P] = (psimp_index)m->idx_count;
    for (i = 0; i < P; ++i) {
        size_t s = m->pstart[i], e = m->pstart[i + 1], start = ni, n, guard;
        for (j = s; j < e; ++j) {
            psimp_index v = rep[m->idx[j]];
            if (ni > start && m->idx[ni - 1] == v) continue;
            m->idx[ni++] = v;
        }
        for (guard = 0; guard < e - s; ++guard) { /* wrap repeats and spikes */
            n = ni - start;
            if (n >= 2 && m->idx[ni - 1] == m->idx[start]) { ni--; continue; }
            for (j = 0; n >= 3 && j < n; ++j)
                if (m->idx[start + (j + n - 1) % n] == m->idx[start + (j + 1) % n]) break;
            if (n < 3 || j == n) break;
            { /* drop corner j and its successor */
                size_t a = start + j, b = start + (j + 1) % n, k, w = start;
                for (k = start; k < ni; ++k)
                    if (k != a && k != b) m->idx[w++] = m->idx[k];
                ni = w;
            }
        }
        if (ni - start < 3 || psimp__lift_poly_area2(m, m->idx + start, ni - start) < 1e-24) {
            ni = start; /* collapsed onto a line: its sides cancel out */
            continue;
        }
        m->pstart[nf] = (psimp_index)start;
        m->pgroup[nf] = m->pgroup[i];
        nf++;
    }
    m->poly_count = nf;
    m->idx_count = ni;
    return PSIMP_OK;
}

/* Splits every polygon that visits a vertex twice (a pinch, possible after welding on partitions
 * with near-coincident vertices) into simple loops; each loop keeps the group and the edges, so
 * edge pairing is unchanged. Loops of (almost) no area are dropped. */
static psimp_result psimp__lift_split_pinches(psimp__lift_mesher *m)
{
    size_t P = m->poly_count, N = m->idx_count, i, j, k, maxn = 3, cap_i = 0, cap_s = 0, cap_g = 0, ni = 0, np = 0, wn;
    psimp_index *mark = PSIMP__LIFT_TMP(&m->t, psimp_index, m->pos_count, 0), *work, *nidx = NULL, *nst = NULL, *ngr = NULL;
    psimp_result r = PSIMP_OK;
    if (!mark) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < m->pos_count; ++i) mark[i] = PSIMP_NONE;
    m->pstart[P] = (psimp_index)N;
    for (i = 0; i < P; ++i) if (m->pstart[i + 1] - m->pstart[i] > maxn) maxn = m->pstart[i + 1] - m->pstart[i];
    if (!(work = PSIMP__LIFT_TMP(&m->t, psimp_index, maxn, 0))) return PSIMP_ERR_OUT_OF_MEMORY;
    if ((r = PSIMP__GROW(m->ctx, nidx, cap_i, N + 1)) != PSIMP_OK) goto fail;
    for (i = 0; i < P && r == PSIMP_OK; ++i) {
        wn = m->pstart[i + 1] - m->pstart[i];
        memcpy(work, m->idx + m->pstart[i], wn * sizeof(psimp_index));
        for (;;) { /* cut off the first loop between two visits of one vertex, until none is left */
            size_t a = wn, b = wn, len, start;
            for (j = 0; j < wn; ++j) {
                if (mark[work[j]] != PSIMP_NONE) { a = mark[work[j]]; b = j; break; }
                mark[work[j]] = (psimp_index)j;
            }
            for (k = 0; k < (b < wn ? b : wn); ++k) mark[work[k]] = PSIMP_NONE;
            start = a < wn ? a : 0;
            len = a < wn ? b - a : wn;
            if (len >= 3 && psimp__lift_poly_area2(m, work + start, len) >= 1e-24) {
                if ((r = PSIMP__GROW(m->ctx, nst, cap_s, np + 2)) != PSIMP_OK) break;
                if ((r = PSIMP__GROW(m->ctx, ngr, cap_g, np + 1)) != PSIMP_OK) break;
                nst[np] = (psimp_index)ni;
                ngr[np++] = m->pgroup[i];
                memcpy(nidx + ni, work + start, len * sizeof(psimp_index));
                ni += len;
            }
            if (a == wn) break;
            memmove(work + a, work + b, (wn - b) * sizeof(psimp_index));
            wn -= b - a;
        }
    }
    if (r != PSIMP_OK) goto fail;
    if ((r = PSIMP__GROW(m->ctx, nst, cap_s, np + 1)) != PSIMP_OK) goto fail;
    psimp__free(m->ctx, m->idx, m->idx_cap * sizeof(psimp_index));
    psimp__free(m->ctx, m->pstart, m->poly_cap * sizeof(psimp_index));
    psimp__free(m->ctx, m->pgroup, m->pgroup_cap * sizeof(psimp_index));
    m->idx = nidx; m->idx_cap = cap_i; m->idx_count = ni;
    m->pstart = nst; m->poly_cap = cap_s; m->poly_count = np;
    m->pgroup = ngr; m->pgroup_cap = cap_g;
    m->pstart[np] = (psimp_index)ni;
    return PSIMP_OK;
fail:
    psimp__free(m->ctx, nidx, cap_i * sizeof(psimp_index));
    psimp__free(m->ctx, nst, cap_s * sizeof(psimp_index));
    psimp__free(m->ctx, ngr, cap_g * sizeof(psimp_index));
    return r;
}

/* Drops removable vertices (degree 2 and collinear in every face using them), unused vertices
 * and groups, and writes the mesh in world coordinates. */
static psimp_result psimp__lift_finish(psimp__lift_mesher *m, psimp_mesh *out, psimp_lift_report *rep)
{
    size_t P = m->poly_count, N = m->idx_count, V = m->pos_count, i, j, nk = 0, G, nv = 0, nf = 0, ni = 0, ng = 0;
    uint64_t *keys = PSIMP__LIFT_TMP(&m->t, uint64_t, N, 0);
    psimp_index *deg = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 1), *vmap = PSIMP__LIFT_TMP(&m->t, psimp_index, V, 0);
    unsigned char *rem = PSIMP__LIFT_TMP(&m->t, unsigned char, V, 0);
    psimp_index *gmap;
    psimp_result r;
    void *ctx = m->ctx;
    G = 3 * m->l->building_count + 1;
    gmap = PSIMP__LIFT_TMP(&m->t, psimp_index, G, 0);
    if (!keys || !deg || !vmap || !rem || !gmap) return PSIMP_ERR_OUT_OF_MEMORY;
    if ((r = PSIMP__GROW(ctx, m->pstart, m->poly_cap, P + 1)) != PSIMP_OK) return r;
    if ((r = psimp__lift_weld(m)) != PSIMP_OK) return r;
    if ((r = psimp__lift_split_pinches(m)) != PSIMP_OK) return r;
    P = m->poly_count;
    N = m->idx_count;
    m->pstart[P] = (psimp_index)N;
    for (i = 0; i < P; ++i)
        for (j = m->pstart[i]; j < m->pstart[i + 1]; ++j) {
            uint64_t u = m->idx[j], v = m->idx[j + 1 < m->pstart[i + 1] ? j + 1 : m->pstart[i]];
            keys[nk++] = u < v ? (u << 32 | v) : (v << 32 | u);
        }
    if ((r = psimp__sort(ctx, keys, nk, sizeof(uint64_t), psimp__lift_cmp_u64, NULL)) != PSIMP_OK) return r;
    for (i = 0; i < nk; ++i)
        if (i == 0 || keys[i] != keys[i - 1]) { deg[keys[i] >> 32]++; deg[keys[i] & 0xFFFFFFFFu]++; }
    for (i = 0; i < V; ++i) { rem[i] = deg[i] == 2; vmap[i] = PSIMP_NONE; }
    for (i = 0; i < P; ++i) {
        size_t s = m->pstart[i], n = m->pstart[i + 1] - s;
        for (j = 0; j < n; ++j) {
            psimp_index u = m->idx[s + j], a = m->idx[s + (j + n - 1) % n], b = m->idx[s + (j + 1) % n];
            if (rem[u] && !psimp__lift_collinear(m->pos + 3 * (size_t)a, m->pos + 3 * (size_t)u, m->pos + 3 * (size_t)b))
                rem[u] = 0;
        }
    }
    for (i = 0; i < G; ++i) gmap[i] = PSIMP_NONE;
    for (i = 0; i < P; ++i) { /* compact in place */
        size_t s = m->pstart[i], e = m->pstart[i + 1], start = ni;
        for (j = s; j < e; ++j)
            if (!rem[m->idx[j]]) m->idx[ni++] = m->idx[j];
        if (ni - start < 3) { ni = start; continue; }
        m->pstart[nf] = (psimp_index)start;
        m->pgroup[nf] = m->pgroup[i];
        gmap[m->pgroup[i]] = 0;
        nf++;
    }
    m->pstart[nf] = (psimp_index)ni;
    for (i = 0; i < G; ++i) /* groups in id order: ground, then roof, wall, ground of each building */
        if (gmap[i] != PSIMP_NONE) gmap[i] = (psimp_index)ng++;
    for (i = 0; i < ni; ++i)
        if (vmap[m->idx[i]] == PSIMP_NONE) vmap[m->idx[i]] = (psimp_index)nv++;
    out->positions = PSIMP__CAST(double *, psimp__alloc_array(ctx, nv, 3 * sizeof(double)));
    out->face_offsets = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, nf + 1, sizeof(psimp_index)));
    out->face_indices = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, ni, sizeof(psimp_index)));
    out->face_group = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, nf, sizeof(psimp_index)));
    out->groups = PSIMP__CAST(psimp_mesh_group *, psimp__calloc_array(ctx, ng, sizeof(psimp_mesh_group)));
    if ((nv && !out->positions) || !out->face_offsets || (ni && !out->face_indices) || (nf && !out->face_group) ||
        (ng && !out->groups)) {
        r = PSIMP_ERR_OUT_OF_MEMORY;
        goto fail;
    }
    for (i = 0; i < V; ++i)
        if (vmap[i] != PSIMP_NONE) {
            double *q = out->positions + 3 * (size_t)vmap[i];
            q[0] = m->pos[3 * i] + m->l->origin_x;
            q[1] = m->pos[3 * i + 1] + m->l->origin_y;
            q[2] = m->pos[3 * i + 2];
        }
    { /* faces sorted by group (stable), so that each group is one run in OBJ files */
        size_t *gcount = PSIMP__LIFT_TMP(&m->t, size_t, ng + 1, 1), k = 0, g;
        psimp_index *fo = PSIMP__LIFT_TMP(&m->t, psimp_index, nf, 0);
        if (!gcount || !fo) { r = PSIMP_ERR_OUT_OF_MEMORY; goto fail; }
        for (i = 0; i < nf; ++i) gcount[gmap[m->pgroup[i]] + 1]++;
        for (g = 0; g < ng; ++g) gcount[g + 1] += gcount[g];
        for (i = 0; i < nf; ++i) fo[gcount[gmap[m->pgroup[i]]]++] = (psimp_index)i;
        for (i = 0; i < nf; ++i) {
            size_t f = fo[i];
            out->face_offsets[i] = (psimp_index)k;
            for (j = m->pstart[f]; j < m->pstart[f + 1]; ++j) out->face_indices[k++] = vmap[m->idx[j]];
            fo[i] = m->pgroup[f]; /* now the raw group of output face i */
        }
        out->face_offsets[nf] = (psimp_index)ni;
        for (i = 0; i < nf; ++i) m->pgroup[i] = fo[i];
    }
    for (i = 0; i < G; ++i) {
        psimp_mesh_group *g;
        int kind = i == 0 ? PSIMP_SURFACE_GROUND : (int)((i - 1) % 3) + 1;
        psimp_index b = i == 0 ? PSIMP_NONE : (psimp_index)((i - 1) / 3);
        if (gmap[i] == PSIMP_NONE) continue;
        g = &out->groups[gmap[i]];
        psimp__lift_group_name(g->name, b, kind);
        g->kind = kind;
        g->building = b;
    }
    for (i = 0; i < nf; ++i) {
        int kind = out->groups[gmap[m->pgroup[i]]].kind;
        out->face_group[i] = gmap[m->pgroup[i]];
        if (!rep) continue;
        if (kind == PSIMP_SURFACE_ROOF) rep->roof_faces++;
        else if (kind == PSIMP_SURFACE_WALL) rep->wall_faces++;
        else rep->ground_faces++;
    }
    out->vertex_count = nv;
    out->face_count = nf;
    out->group_count = ng;
    return PSIMP_OK;
fail:
    psimp__free(ctx, out->positions, nv * 3 * sizeof(double));
    psimp__free(ctx, out->face_offsets, (nf + 1) * sizeof(psimp_index));
    psimp__free(ctx, out->face_indices, ni * sizeof(psimp_index));
    psimp__free(ctx, out->face_group, nf * sizeof(psimp_index));
    psimp__free(ctx, out->groups, ng * sizeof(psimp_mesh_group));
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = ctx;
    return r;
}

static psimp_result psimp__lift_check_labelling(const psimp_partition *p, const psimp_lift_labelling *l)
{
    size_t f;
    if (!l || l->face_count != p->face_count || l->label_count == 0 || !l->label_abc ||
        (p->face_count && (!l->face_label || !l->face_building)))
        return PSIMP_ERR_INVALID_ARGUMENT;
    if (l->building_count >= PSIMP_NONE / 4) return PSIMP_ERR_TOO_LARGE;
    for (f = 0; f < p->face_count; ++f) {
        psimp_index lab = l->face_label[f], b = l->face_building[f];
        if (lab >= l->label_count || (lab == 0) != (b == PSIMP_NONE) || (b != PSIMP_NONE && b >= l->building_count))
            return PSIMP_ERR_INVALID_ARGUMENT;
    }
    for (f = 0; f < 3 * l->label_count; ++f)
        if (!psimp__isfinite(l->label_abc[f])) return PSIMP_ERR_NONFINITE;
    return PSIMP_OK;
}

static psimp_result psimp__lift_mesher_alloc(psimp__lift_mesher *m)
{
    const psimp_partition *p = m->p;
    size_t V = p->vertex_count, H = p->halfedge_count, F = p->face_count, h, v;
    psimp__lift_tmp *t = &m->t;
    m->vout_off = PSIMP__LIFT_TMP(t, size_t, V + 1, 1);
    m->vout = PSIMP__LIFT_TMP(t, psimp_index, H, 0);
    m->vz_off = PSIMP__LIFT_TMP(t, size_t, V + 1, 1);
    m->vz_n = PSIMP__LIFT_TMP(t, psimp_index, V, 1);
    m->vz_id = PSIMP__LIFT_TMP(t, psimp_index, H + V, 0);
    m->vg = PSIMP__LIFT_TMP(t, psimp_index, V, 0);
    m->he_vid = PSIMP__LIFT_TMP(t, psimp_index, H, 0);
    m->cross = PSIMP__LIFT_TMP(t, psimp_index, H, 0);
    m->region_of = PSIMP__LIFT_TMP(t, psimp_index, F, 0);
    m->rc = PSIMP__LIFT_TMP(t, psimp_index, V, 1);
    m->out_b = PSIMP__LIFT_TMP(t, psimp_index, V, 0);
    if (!m->vout_off || !m->vout || !m->vz_off || !m->vz_n || !m->vz_id || !m->vg || !m->he_vid || !m->cross ||
        !m->region_of || !m->rc || !m->out_b)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < H; ++h) { m->vout_off[p->halfedges[h].origin + 1]++; m->he_vid[h] = PSIMP_NONE; }
    for (v = 0; v < V; ++v) {
        m->vz_off[v + 1] = m->vz_off[v] + m->vout_off[v + 1] + 1;
        m->vout_off[v + 1] += m->vout_off[v];
        m->out_b[v] = PSIMP_NONE;
    }
    for (h = 0; h < H; ++h) { /* fill, using vz_n as the cursor, then reset it */
        v = p->halfedges[h].origin;
        m->vout[m->vout_off[v] + m->vz_n[v]++] = (psimp_index)h;
    }
    for (v = 0; v < V; ++v) m->vz_n[v] = 0;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_lift_mesh(const psimp_partition *p, const psimp_lift_labelling *l,
                                       const psimp_lift_options *opt, psimp_mesh *out, psimp_lift_report *rep)
{
    psimp__lift_mesher m;
    psimp_index *members, *bnd;
    psimp_result r;
    int ground_on = !(opt && opt->no_ground), bottoms_on = !(opt && opt->no_bottoms);
    void *ctx = opt ? opt->alloc_ctx : NULL;
    size_t f;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = ctx;
    if (rep) memset(rep, 0, sizeof(*rep));
    if ((r = psimp__lift_check_partition(p)) != PSIMP_OK) return r;
    if ((r = psimp__lift_check_labelling(p, l)) != PSIMP_OK) return r;
    memset(&m, 0, sizeof m);
    m.p = p;
    m.l = l;
    m.ctx = ctx;
    m.t.ctx = ctx;
    psimp__lift_config(opt, &m.cfg);
    if ((r = psimp__lift_mesher_alloc(&m)) != PSIMP_OK) goto done;
    members = PSIMP__LIFT_TMP(&m.t, psimp_index, p->face_count, 0);
    bnd = PSIMP__LIFT_TMP(&m.t, psimp_index, p->halfedge_count, 0);
    if (!members || !bnd) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    if ((r = psimp__lift_vertices(&m)) != PSIMP_OK) goto done;
    if ((r = psimp__lift_crossings(&m)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.75)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if ((r = psimp__lift_regions(&m, 0, ground_on, members, bnd)) != PSIMP_OK) goto done;
    if (bottoms_on && (r = psimp__lift_regions(&m, 1, 0, members, bnd)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.85)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if ((r = psimp__lift_pieces(&m)) != PSIMP_OK) goto done;
    if ((r = psimp__lift_link_pieces(&m)) != PSIMP_OK) goto done;
    if ((r = psimp__lift_walls(&m)) != PSIMP_OK) goto done;
    if (psimp__lift_progress(opt, 0.95)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if ((r = psimp__lift_finish(&m, out, rep)) != PSIMP_OK) goto done;
    if (rep) {
        unsigned char *used = PSIMP__LIFT_TMP(&m.t, unsigned char, l->label_count, 1);
        if (!used) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
        for (f = 0; f < p->face_count; ++f) used[l->face_label[f]] = 1;
        for (f = 0; f < l->label_count; ++f) rep->labels_used += used[f];
        rep->cells = p->face_count;
        rep->labels = l->usable_labels;
        rep->buildings = l->building_count;
        rep->faces = out->face_count;
        rep->vertices = out->vertex_count;
        rep->assigned_points = l->assigned_points;
        rep->unassigned_points = l->unassigned_points;
        rep->energy_before = l->energy_before;
        rep->energy_after = l->energy_after;
        rep->fallback_regions = m.fallback;
        if (m.note) {
            size_t n = strlen(m.note);
            if (n >= sizeof rep->note) n = sizeof rep->note - 1;
            memcpy(rep->note, m.note, n);
            rep->note[n] = '\0';
        }
    }
    if (psimp__lift_progress(opt, 1.0)) r = PSIMP_ERR_CANCELLED;
done:
    psimp__free(ctx, m.pos, m.pos_cap * sizeof(double));
    psimp__free(ctx, m.idx, m.idx_cap * sizeof(psimp_index));
    psimp__free(ctx, m.pstart, m.poly_cap * sizeof(psimp_index));
    psimp__free(ctx, m.pgroup, m.pgroup_cap * sizeof(psimp_index));
    psimp__free(ctx, m.pieces, m.piece_cap * sizeof(psimp__lift_piece));
    psimp__lift_tmp_free(&m.t);
    if (r != PSIMP_OK) {
        psimp_mesh_free(out);
        memset(out, 0, sizeof(*out));
        out->alloc_ctx = ctx;
        if (rep) memset(rep, 0, sizeof(*rep));
    }
    return r;
}

PSIMP_API psimp_result psimp_lift(const psimp_lift_input *input, const psimp_lift_options *opt, psimp_mesh *out,
                                  psimp_lift_report *report)
{
    psimp_lift_labelling l;
    psimp_result r;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = opt ? opt->alloc_ctx : NULL;
    if (report) memset(report, 0, sizeof(*report));
    r = psimp_lift_label(input, opt, &l);
    if (r != PSIMP_OK) return r;
    r = psimp_lift_mesh(input->partition, &l, opt, out, report);
    psimp_lift_labelling_free(&l);
    return r;
}
