/* =========================================================================
 * >>segments   3D line segments and their projection to 2D (paper 4)     [impl]
 * =========================================================================
 * Works relative to the cloud's mean (UTM data) with two xy grids of point indices: one over all
 * points (support and height queries), one per region (its occupancy). Decisions where the paper
 * is silent: intersection support is binned along the line at the point spacing; a bin counts
 * when both regions have points within support_distance in it or its two neighbours; gaps longer
 * than `gap` split. Outlines: the occupancy cells of a region (one-cell holes filled) are traced
 * into loops (inside on the left), simplified by Douglas-Peucker, each piece fitted by total
 * least squares on its cells' points, then moved onto the edge of the region's points: at up to
 * 8 stations along it, the fixed point e = mean(s | s >= e - D) + D / 2 of the points' outward
 * offsets s (unbiased for a uniform density, insensitive to noise), and a line through them.
 * An outline piece with (almost) no points of other regions beyond it is the data extent (the
 * scan ends there), not an edge: dropped. Beyond the paper (our decision, a known urban pre-step):
 * segments closer than max(1 m, 4 spacing) form groups (buildings); within a group, directions
 * within snap_angle modulo 90 degrees of a greedy cluster (longest first) are snapped to the
 * cluster's length-weighted mean, so parallel/orthogonal lines are exact; short outline pieces of
 * minor clusters (corner cuts of the tracing) are dropped; near-collinear overlapping segments
 * are merged into one (exact duplicates of one edge only add slivers to the partition). */

typedef struct psimp__seg_grid {
    double x0, y0, cell;
    size_t nx, ny, npts;
    psimp_index *start;   /* nx * ny + 1 */
    psimp_index *pts;     /* npts point indices, by cell */
} psimp__seg_grid;

typedef struct psimp__seg_run {
    const psimp_pointcloud *cloud;
    const psimp_planes *pl;
    const psimp_segment_options *opt;
    void *ctx;
    double ref[3];
    double spacing, tau, gap, minlen, par_cos, cell, tol, step, band, link, snap, cut;
    size_t min_outline;          /* regions with fewer points give no outline */
    psimp_index *rstart, *rpts;  /* points of each region: rpts[rstart[r] .. rstart[r + 1]) */
    size_t nrpts;
    double *rbox;                /* 4 per region: local xmin, ymin, xmax, ymax */
    psimp__seg_grid all;
    /* scratch, reused */
    double *buf; size_t buf_cap;
    unsigned char *flags; size_t flags_cap;
    /* output */
    psimp_segment_set *out;
    size_t cap[4];               /* capacities of segments, provenance, likelihood, planes */
} psimp__seg_run;

static void psimp__seg_grid_free(void *ctx, psimp__seg_grid *g)
{
    if (g->start) psimp__free(ctx, g->start, (g->nx * g->ny + 1) * sizeof(psimp_index));
    psimp__free(ctx, g->pts, g->npts * sizeof(psimp_index));
    g->start = NULL; g->pts = NULL; g->npts = 0;
}

static size_t psimp__seg_cell_of(const psimp__seg_grid *g, double x, double y)
{
    double fx = (x - g->x0) / g->cell, fy = (y - g->y0) / g->cell;
    size_t ix = fx <= 0.0 ? 0 : (size_t)fx, iy = fy <= 0.0 ? 0 : (size_t)fy;
    if (ix >= g->nx) ix = g->nx - 1;
    if (iy >= g->ny) iy = g->ny - 1;
    return iy * g->nx + ix;
}

/* Grid of cell `cell` over the box (local xy, plus a margin) of the points idx[0, n)
 * (idx NULL: all points). The cell grows when the box would need more than 4 n + 4096 cells. */
static psimp_result psimp__seg_grid_build(psimp__seg_run *R, psimp__seg_grid *g, const psimp_index *idx, size_t n,
                                          const double *box, double cell)
{
    const double *xyz = R->cloud->xyz;
    double w = box[2] - box[0], h = box[3] - box[1];
    size_t i, cells;
    memset(g, 0, sizeof *g);
    if (!(cell > 0.0)) cell = 1.0;
    while ((w / cell + 4.0) * (h / cell + 4.0) > 4.0 * (double)n + 4096.0) cell *= 1.5;
    g->cell = cell;
    /* 1.5 cells of margin: border cells stay empty despite rounding (outline tracing needs it) */
    g->x0 = box[0] - 1.5 * cell; g->y0 = box[1] - 1.5 * cell;
    g->nx = (size_t)(w / cell) + 4; g->ny = (size_t)(h / cell) + 4;
    cells = g->nx * g->ny;
    g->start = PSIMP__CAST(psimp_index *, psimp__calloc_array(R->ctx, cells + 1, sizeof(psimp_index)));
    g->pts = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, n, sizeof(psimp_index)));
    g->npts = n;
    if (!g->start || (n && !g->pts)) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < n; ++i) {
        size_t p = idx ? idx[i] : i;
        g->start[psimp__seg_cell_of(g, xyz[3 * p] - R->ref[0], xyz[3 * p + 1] - R->ref[1]) + 1]++;
    }
    for (i = 0; i < cells; ++i) g->start[i + 1] += g->start[i];
    for (i = 0; i < n; ++i) { /* start[c] is the next free slot of cell c - 1 after the shift */
        size_t p = idx ? idx[i] : i;
        size_t c = psimp__seg_cell_of(g, xyz[3 * p] - R->ref[0], xyz[3 * p + 1] - R->ref[1]);
        g->pts[g->start[c]++] = (psimp_index)p;
    }
    for (i = cells; i > 0; --i) g->start[i] = g->start[i - 1];
    g->start[0] = 0;
    return PSIMP_OK;
}

/* Cell index range [*x0, *x1] x [*y0, *y1] covering a local box. */
static void psimp__seg_grid_range(const psimp__seg_grid *g, double bx0, double by0, double bx1, double by1,
                                  size_t *x0, size_t *y0, size_t *x1, size_t *y1)
{
    size_t a = psimp__seg_cell_of(g, bx0, by0), b = psimp__seg_cell_of(g, bx1, by1);
    *x0 = a % g->nx; *y0 = a / g->nx; *x1 = b % g->nx; *y1 = b / g->nx;
}

static psimp_result psimp__seg_push(psimp__seg_run *R, double x0, double y0, double x1, double y1, int prov,
                                    double lik, psimp_index pa, psimp_index pb)
{
    psimp_segment_set *o = R->out;
    size_t need = o->count + 1;
    psimp_result r = PSIMP_OK;
    if (!(psimp__isfinite(x0) && psimp__isfinite(y0) && psimp__isfinite(x1) && psimp__isfinite(y1))) return PSIMP_OK;
    r = PSIMP__GROW(R->ctx, o->segments, R->cap[0], need);
    if (r == PSIMP_OK) r = PSIMP__GROW(R->ctx, o->provenance, R->cap[1], need);
    if (r == PSIMP_OK) r = PSIMP__GROW(R->ctx, o->facade_likelihood, R->cap[2], need);
    if (r == PSIMP_OK) r = PSIMP__GROW(R->ctx, o->planes, R->cap[3], 2 * need);
    if (r != PSIMP_OK) return r;
    o->segments[o->count].x0 = x0 + R->ref[0]; o->segments[o->count].y0 = y0 + R->ref[1];
    o->segments[o->count].x1 = x1 + R->ref[0]; o->segments[o->count].y1 = y1 + R->ref[1];
    o->provenance[o->count] = prov;
    o->facade_likelihood[o->count] = lik < 0.0 ? 0.0 : lik > 1.0 ? 1.0 : lik;
    o->planes[2 * o->count] = pa;
    o->planes[2 * o->count + 1] = pb;
    o->count++;
    return PSIMP_OK;
}

static psimp_result psimp__seg_need_buf(psimp__seg_run *R, size_t n)
{
    return PSIMP__GROW(R->ctx, R->buf, R->buf_cap, n);
}
static psimp_result psimp__seg_need_flags(psimp__seg_run *R, size_t n)
{
    return PSIMP__GROW(R->ctx, R->flags, R->flags_cap, n);
}

/* Plane in local coordinates: n . p + d = 0 with p = world - ref. */
static double psimp__seg_local_d(const psimp__seg_run *R, const psimp_plane3 *p)
{
    return p->d + p->nx * R->ref[0] + p->ny * R->ref[1] + p->nz * R->ref[2];
}

/* Bins t values (buf: t, then 1 or 2 for the region) and pushes the covered runs. */
static psimp_result psimp__seg_runs(psimp__seg_run *R, size_t m, const double *x, const double *u,
                                    double lik, psimp_index a, psimp_index b)
{
    double tmin = R->buf[0], tmax = R->buf[0], bin = R->spacing;
    size_t i, nb, gapb, run0 = 0, last = 0;
    int in_run = 0;
    psimp_result r;
    for (i = 0; i < m; ++i) {
        if (R->buf[2 * i] < tmin) tmin = R->buf[2 * i];
        if (R->buf[2 * i] > tmax) tmax = R->buf[2 * i];
    }
    if ((tmax - tmin) / bin > 1048576.0) bin = (tmax - tmin) / 1048576.0;
    nb = (size_t)((tmax - tmin) / bin) + 1;
    r = psimp__seg_need_flags(R, 2 * nb);
    if (r != PSIMP_OK) return r;
    memset(R->flags, 0, 2 * nb);
    for (i = 0; i < m; ++i) {
        size_t k = (size_t)((R->buf[2 * i] - tmin) / bin);
        if (k >= nb) k = nb - 1;
        R->flags[k] |= (unsigned char)(R->buf[2 * i + 1] > 1.5 ? 2 : 1);
    }
    for (i = 0; i < nb; ++i) { /* covered: both regions within one bin */
        unsigned char f = R->flags[i];
        if (i > 0) f |= R->flags[i - 1] & 3;
        if (i + 1 < nb) f |= R->flags[i + 1] & 3;
        R->flags[nb + i] = (unsigned char)(f == 3);
    }
    gapb = (size_t)(R->gap / bin);
    for (i = 0; i <= nb; ++i) {
        int cov = i < nb && R->flags[nb + i];
        if (cov && !in_run) { in_run = 1; run0 = i; }
        if (cov) last = i;
        if (in_run && (i == nb || (!cov && i - last > gapb))) {
            double t0 = tmin + (double)run0 * bin, t1 = tmin + (double)(last + 1) * bin;
            in_run = 0;
            if (t1 - t0 >= R->minlen) {
                r = psimp__seg_push(R, x[0] + t0 * u[0], x[1] + t0 * u[1], x[0] + t1 * u[0], x[1] + t1 * u[1],
                                    PSIMP_SEGMENT_INTERSECTION, lik, a, b);
                if (r != PSIMP_OK) return r;
            }
        }
    }
    return PSIMP_OK;
}

/* Segments on the intersection line of adjacent planes a and b. */
static psimp_result psimp__seg_pair(psimp__seg_run *R, psimp_index a, psimp_index b)
{
    const psimp_detected_plane *A = &R->pl->planes[a], *B = &R->pl->planes[b];
    const double *xyz = R->cloud->xyz;
    double na[3], nb[3], u[3], x[3], c1[3], c2[3], c3[3], len, det, d1, d2, d3, m[3], box[4];
    size_t x0, y0, x1, y1, ix, iy, k, cnt = 0;
    psimp_result r;
    int i;
    na[0] = A->plane.nx; na[1] = A->plane.ny; na[2] = A->plane.nz;
    nb[0] = B->plane.nx; nb[1] = B->plane.ny; nb[2] = B->plane.nz;
    if (fabs(na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]) > R->par_cos) return PSIMP_OK;
    u[0] = na[1] * nb[2] - na[2] * nb[1]; u[1] = na[2] * nb[0] - na[0] * nb[2]; u[2] = na[0] * nb[1] - na[1] * nb[0];
    len = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    if (!(len > 0.0)) return PSIMP_OK;
    for (i = 0; i < 3; ++i) u[i] /= len;
    if (u[0] * u[0] + u[1] * u[1] < 0.01) return PSIMP_OK; /* near-vertical line: a point in 2D */
    for (i = 0; i < 3; ++i) m[i] = 0.5 * (A->centroid[i] + B->centroid[i]) - R->ref[i];
    /* the line's point nearest m: planes na.x = d1, nb.x = d2, u.x = d3 */
    d1 = -psimp__seg_local_d(R, &A->plane); d2 = -psimp__seg_local_d(R, &B->plane);
    d3 = u[0] * m[0] + u[1] * m[1] + u[2] * m[2];
    c1[0] = nb[1] * u[2] - nb[2] * u[1]; c1[1] = nb[2] * u[0] - nb[0] * u[2]; c1[2] = nb[0] * u[1] - nb[1] * u[0];
    c2[0] = u[1] * na[2] - u[2] * na[1]; c2[1] = u[2] * na[0] - u[0] * na[2]; c2[2] = u[0] * na[1] - u[1] * na[0];
    for (i = 0; i < 3; ++i) c3[i] = u[i] * len; /* na x nb */
    det = na[0] * c1[0] + na[1] * c1[1] + na[2] * c1[2];
    if (!(fabs(det) > 1e-12)) return PSIMP_OK;
    for (i = 0; i < 3; ++i) x[i] = (d1 * c1[i] + d2 * c2[i] + d3 * c3[i]) / det;
    /* support: points of a or b within tau of the line, inside both boxes (+ tau) */
    box[0] = (R->rbox[4 * a] > R->rbox[4 * b] ? R->rbox[4 * a] : R->rbox[4 * b]) - R->tau;
    box[1] = (R->rbox[4 * a + 1] > R->rbox[4 * b + 1] ? R->rbox[4 * a + 1] : R->rbox[4 * b + 1]) - R->tau;
    box[2] = (R->rbox[4 * a + 2] < R->rbox[4 * b + 2] ? R->rbox[4 * a + 2] : R->rbox[4 * b + 2]) + R->tau;
    box[3] = (R->rbox[4 * a + 3] < R->rbox[4 * b + 3] ? R->rbox[4 * a + 3] : R->rbox[4 * b + 3]) + R->tau;
    if (box[0] > box[2] || box[1] > box[3]) return PSIMP_OK;
    psimp__seg_grid_range(&R->all, box[0], box[1], box[2], box[3], &x0, &y0, &x1, &y1);
    for (iy = y0; iy <= y1; ++iy)
        for (ix = x0; ix <= x1; ++ix) {
            size_t c = iy * R->all.nx + ix;
            for (k = R->all.start[c]; k < R->all.start[c + 1]; ++k) {
                size_t p = R->all.pts[k];
                int32_t l = R->pl->labels[p];
                double v[3], t, d2v;
                if (l != (int32_t)a && l != (int32_t)b) continue;
                for (i = 0; i < 3; ++i) v[i] = xyz[3 * p + (size_t)i] - R->ref[i] - x[i];
                t = v[0] * u[0] + v[1] * u[1] + v[2] * u[2];
                d2v = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] - t * t;
                if (d2v > R->tau * R->tau) continue;
                r = psimp__seg_need_buf(R, 2 * cnt + 2);
                if (r != PSIMP_OK) return r;
                R->buf[2 * cnt] = t;
                R->buf[2 * cnt + 1] = l == (int32_t)a ? 1.0 : 2.0;
                cnt++;
            }
        }
    if (cnt < 4) return PSIMP_OK;
    return psimp__seg_runs(R, cnt, x, u, (A->kind == PSIMP_PLANE_VERTICAL || B->kind == PSIMP_PLANE_VERTICAL) ? 0.9 : 0.1, a, b);
}

static int psimp__seg_cmp_double(const void *a, const void *b, void *ctx)
{
    double x = *PSIMP__CAST(const double *, a), y = *PSIMP__CAST(const double *, b);
    (void)ctx;
    return x < y ? -1 : x > y ? 1 : 0;
}

/* The trace of a vertical plane: its points projected on the line, split at gaps. */
static psimp_result psimp__seg_facade(psimp__seg_run *R, psimp_index p)
{
    const psimp_detected_plane *P = &R->pl->planes[p];
    const double *xyz = R->cloud->xyz;
    size_t lo = R->rstart[p], hi = R->rstart[p + 1], n = hi - lo, i, s;
    double nx = P->plane.nx, ny = P->plane.ny, len = sqrt(nx * nx + ny * ny), c[2], dir[2];
    psimp_result r;
    if (n < 3 || !(len > 0.0)) return PSIMP_OK;
    c[0] = P->centroid[0] - R->ref[0]; c[1] = P->centroid[1] - R->ref[1];
    dir[0] = -ny / len; dir[1] = nx / len;
    r = psimp__seg_need_buf(R, n);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < n; ++i) {
        size_t q = R->rpts[lo + i];
        R->buf[i] = (xyz[3 * q] - R->ref[0] - c[0]) * dir[0] + (xyz[3 * q + 1] - R->ref[1] - c[1]) * dir[1];
    }
    r = psimp__sort(R->ctx, R->buf, n, sizeof(double), psimp__seg_cmp_double, NULL);
    if (r != PSIMP_OK) return r;
    for (s = 0, i = 1; i <= n; ++i) {
        if (i < n && R->buf[i] - R->buf[i - 1] <= R->gap) continue;
        if (i - s >= 3 && R->buf[i - 1] - R->buf[s] >= R->minlen) {
            double t0 = R->buf[s], t1 = R->buf[i - 1];
            r = psimp__seg_push(R, c[0] + t0 * dir[0], c[1] + t0 * dir[1], c[0] + t1 * dir[0], c[1] + t1 * dir[1],
                                PSIMP_SEGMENT_FACADE, 1.0, p, PSIMP_NONE);
            if (r != PSIMP_OK) return r;
        }
        s = i;
    }
    return PSIMP_OK;
}

/* ---- region outlines ---- */

typedef struct psimp__seg_loop {
    size_t n, cap_v, cap_c, cap_b, nb, cap_s;
    size_t *v;       /* n loop vertices, corner index vy * (nx + 1) + vx */
    size_t *cell;    /* n cells left of the loop's unit edges */
    size_t *brk;     /* nb Douglas-Peucker breakpoints (vertex positions), sorted */
    size_t *stack;
} psimp__seg_loop;

static void psimp__seg_loop_free(void *ctx, psimp__seg_loop *L)
{
    psimp__free(ctx, L->v, L->cap_v * sizeof(size_t));
    psimp__free(ctx, L->cell, L->cap_c * sizeof(size_t));
    psimp__free(ctx, L->brk, L->cap_b * sizeof(size_t));
    psimp__free(ctx, L->stack, L->cap_s * sizeof(size_t));
}

static int psimp__seg_occ(const psimp__seg_grid *g, size_t c) { return g->start[c + 1] > g->start[c]; }
#define PSIMP__SEG_OCC 16u /* flags bit: occupied after hole filling; bits 0..3: sides visited */

/* Follows the outline from (cell c, side s) with the occupied cells on the left (sides S, E, N,
 * W = 0..3; at a vertex: left turn, else straight, else right turn). Marks visited sides. */
static psimp_result psimp__seg_trace(void *ctx, const psimp__seg_grid *g, unsigned char *vis, size_t c, int s,
                                     psimp__seg_loop *L)
{
    static const int dx[4] = {1, 0, -1, 0}, dy[4] = {0, 1, 0, -1}, vx[4] = {0, 1, 1, 0}, vy[4] = {0, 0, 1, 1};
    size_t cc = c, limit = 4 * g->nx * g->ny;
    int ss = s;
    psimp_result r;
    L->n = 0;
    do {
        ptrdiff_t nx = (ptrdiff_t)g->nx, dir, left;
        size_t al, ar;
        if (L->n >= limit) return PSIMP_ERR_INTERNAL;
        vis[cc] = (unsigned char)(vis[cc] | (1u << ss));
        r = PSIMP__GROW(ctx, L->v, L->cap_v, L->n + 1);
        if (r == PSIMP_OK) r = PSIMP__GROW(ctx, L->cell, L->cap_c, L->n + 1);
        if (r != PSIMP_OK) return r;
        L->v[L->n] = (cc / g->nx + (size_t)vy[ss]) * (g->nx + 1) + cc % g->nx + (size_t)vx[ss];
        L->cell[L->n++] = cc;
        dir = dx[ss] + dy[ss] * nx;
        left = dx[(ss + 1) % 4] + dy[(ss + 1) % 4] * nx;
        al = (size_t)((ptrdiff_t)cc + dir);
        ar = (size_t)((ptrdiff_t)cc + dir - left);
        if (!(vis[al] & PSIMP__SEG_OCC)) ss = (ss + 1) % 4;
        else if (!(vis[ar] & PSIMP__SEG_OCC)) cc = al;
        else { cc = ar; ss = (ss + 3) % 4; }
    } while (cc != c || ss != s);
    return PSIMP_OK;
}

static void psimp__seg_vertex(const psimp__seg_grid *g, size_t v, double *x, double *y)
{
    *x = g->x0 + (double)(v % (g->nx + 1)) * g->cell;
    *y = g->y0 + (double)(v / (g->nx + 1)) * g->cell;
}

/* Douglas-Peucker on the closed loop; breakpoints sorted in L->brk (first is 0). */
static psimp_result psimp__seg_simplify(void *ctx, const psimp__seg_grid *g, psimp__seg_loop *L, double tol)
{
    size_t n = L->n, i, f = 0, ns = 0;
    double x0, y0, best = -1.0;
    psimp_result r;
    L->nb = 0;
    psimp__seg_vertex(g, L->v[0], &x0, &y0);
    for (i = 1; i < n; ++i) {
        double x, y;
        psimp__seg_vertex(g, L->v[i], &x, &y);
        if ((x - x0) * (x - x0) + (y - y0) * (y - y0) > best) { best = (x - x0) * (x - x0) + (y - y0) * (y - y0); f = i; }
    }
    r = PSIMP__GROW(ctx, L->brk, L->cap_b, 2);
    if (r == PSIMP_OK) r = PSIMP__GROW(ctx, L->stack, L->cap_s, 4);
    if (r != PSIMP_OK) return r;
    L->brk[L->nb++] = 0;
    if (f == 0) return PSIMP_OK;
    L->brk[L->nb++] = f;
    L->stack[ns++] = 0; L->stack[ns++] = f; L->stack[ns++] = f; L->stack[ns++] = n;
    while (ns) {
        size_t j = L->stack[--ns], a = L->stack[--ns], k, kbest = 0;
        double ax, ay, bx, by, ux, uy, len, dmax = 0.0;
        if (j - a < 2) continue;
        psimp__seg_vertex(g, L->v[a], &ax, &ay);
        psimp__seg_vertex(g, L->v[j % n], &bx, &by);
        ux = bx - ax; uy = by - ay; len = sqrt(ux * ux + uy * uy);
        for (k = a + 1; k < j; ++k) {
            double x, y, d;
            psimp__seg_vertex(g, L->v[k], &x, &y);
            d = len > 0.0 ? fabs((x - ax) * uy - (y - ay) * ux) / len : sqrt((x - ax) * (x - ax) + (y - ay) * (y - ay));
            if (d > dmax) { dmax = d; kbest = k; }
        }
        if (dmax <= tol) continue;
        r = PSIMP__GROW(ctx, L->brk, L->cap_b, L->nb + 1);
        if (r == PSIMP_OK) r = PSIMP__GROW(ctx, L->stack, L->cap_s, ns + 4);
        if (r != PSIMP_OK) return r;
        L->brk[L->nb++] = kbest;
        L->stack[ns++] = a; L->stack[ns++] = kbest; L->stack[ns++] = kbest; L->stack[ns++] = j;
    }
    for (i = 1; i < L->nb; ++i) { /* insertion sort: few breakpoints */
        size_t v = L->brk[i], j = i;
        while (j > 0 && L->brk[j - 1] > v) { L->brk[j] = L->brk[j - 1]; --j; }
        L->brk[j] = v;
    }
    return PSIMP_OK;
}

/* Total least squares line of the points in the piece's cells: centre c, unit direction u. */
static int psimp__seg_fit_piece(const psimp__seg_run *R, const psimp__seg_grid *g, const psimp__seg_loop *L,
                                size_t ia, size_t ib, double *c, double *u)
{
    const double *xyz = R->cloud->xyz;
    double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0, cnt = 0, mx, my, a, b, d, ang;
    size_t e, k, prev = (size_t)-1;
    for (e = ia; e < ib; ++e) {
        size_t cell = L->cell[e % L->n];
        if (cell == prev) continue;
        prev = cell;
        for (k = g->start[cell]; k < g->start[cell + 1]; ++k) {
            size_t p = g->pts[k];
            double x = xyz[3 * p] - R->ref[0] - g->x0, y = xyz[3 * p + 1] - R->ref[1] - g->y0;
            sx += x; sy += y; sxx += x * x; sxy += x * y; syy += y * y; cnt += 1.0;
        }
    }
    if (cnt < 3.0) return 0;
    mx = sx / cnt; my = sy / cnt;
    a = sxx / cnt - mx * mx; b = sxy / cnt - mx * my; d = syy / cnt - my * my;
    ang = 0.5 * atan2(2.0 * b, a - d); /* major axis of the 2x2 covariance */
    u[0] = cos(ang); u[1] = sin(ang);
    c[0] = mx + g->x0; c[1] = my + g->y0;
    return 1;
}

/* Offset e (along the outward normal nout, from c) of the region's edge beside t in [lo, hi]:
 * the fixed point of e = mean(s | s >= e - D) + D / 2 over the region's points there. Returns 1
 * when enough points were found (else e is left). */
static int psimp__seg_edge_offset(psimp__seg_run *R, const psimp__seg_grid *g, const double *c, const double *u,
                                  const double *nout, double lo, double hi, double *e, psimp_result *res)
{
    const double *xyz = R->cloud->xyz;
    double D = R->band, bx[4], pa[2], pb[2], emax = -1e300, est;
    size_t x0, y0, x1, y1, ix, iy, k, m = 0, it;
    pa[0] = c[0] + lo * u[0]; pa[1] = c[1] + lo * u[1]; pb[0] = c[0] + hi * u[0]; pb[1] = c[1] + hi * u[1];
    bx[0] = (pa[0] < pb[0] ? pa[0] : pb[0]) - 3.0 * D; bx[2] = (pa[0] > pb[0] ? pa[0] : pb[0]) + 3.0 * D;
    bx[1] = (pa[1] < pb[1] ? pa[1] : pb[1]) - 3.0 * D; bx[3] = (pa[1] > pb[1] ? pa[1] : pb[1]) + 3.0 * D;
    psimp__seg_grid_range(g, bx[0], bx[1], bx[2], bx[3], &x0, &y0, &x1, &y1);
    for (iy = y0; iy <= y1; ++iy)
        for (ix = x0; ix <= x1; ++ix)
            for (k = g->start[iy * g->nx + ix]; k < g->start[iy * g->nx + ix + 1]; ++k) {
                size_t p = g->pts[k];
                double x = xyz[3 * p] - R->ref[0] - c[0], y = xyz[3 * p + 1] - R->ref[1] - c[1];
                double t = x * u[0] + y * u[1], s = x * nout[0] + y * nout[1];
                if (t < lo || t > hi || s < -3.0 * D || s > 2.0 * D) continue;
                *res = psimp__seg_need_buf(R, m + 1);
                if (*res != PSIMP_OK) return 0;
                R->buf[m++] = s;
                if (s > emax) emax = s;
            }
    if (m < 6) return 0;
    est = emax;
    for (it = 0; it < 24; ++it) {
        double sum = 0.0, cnt = 0.0, ne;
        for (k = 0; k < m; ++k) if (R->buf[k] >= est - D) { sum += R->buf[k]; cnt += 1.0; }
        if (cnt < 3.0) return 0;
        ne = sum / cnt + 0.5 * D;
        if (fabs(ne - est) < 1e-4 * D) { est = ne; break; }
        est = ne;
    }
    *e = est;
    return 1;
}

/* Moves the line (c, u) onto the region's edge: edge offsets at up to 8 stations along the piece,
 * a least-squares line e = alpha + beta t through them (so a tilted first fit is corrected). */
static psimp_result psimp__seg_to_edge(psimp__seg_run *R, const psimp__seg_grid *g, double *c, double *u,
                                       double *nout, const double *pa, const double *pb)
{
    double D = R->band;
    psimp_result r = PSIMP_OK;
    int pass;
    for (pass = 0; pass < 3; ++pass) {
        double ta = (pa[0] - c[0]) * u[0] + (pa[1] - c[1]) * u[1], tb = (pb[0] - c[0]) * u[0] + (pb[1] - c[1]) * u[1];
        double lo = ta + 0.25 * D, hi = tb - 0.25 * D, st = 0, se = 0, stt = 0, ste = 0, nv = 0, w, alpha, beta, len;
        int ns, i;
        if (hi - lo < D) { lo = ta; hi = tb; }
        ns = (int)((hi - lo) / (1.2 * D));
        if (ns < 1) ns = 1;
        if (ns > 8) ns = 8;
        w = (hi - lo) / ns;
        for (i = 0; i < ns; ++i) {
            double e, t0 = lo + i * w;
            if (!psimp__seg_edge_offset(R, g, c, u, nout, t0, t0 + w, &e, &r)) { if (r != PSIMP_OK) return r; continue; }
            st += t0 + 0.5 * w; se += e; stt += (t0 + 0.5 * w) * (t0 + 0.5 * w); ste += (t0 + 0.5 * w) * e; nv += 1.0;
        }
        if (nv < 1.0) break;
        if (nv < 2.0 || nv * stt - st * st <= 0.0) { c[0] += se / nv * nout[0]; c[1] += se / nv * nout[1]; break; }
        beta = (nv * ste - st * se) / (nv * stt - st * st);
        alpha = (se - beta * st) / nv;
        c[0] += alpha * nout[0]; c[1] += alpha * nout[1];
        u[0] += beta * nout[0]; u[1] += beta * nout[1];
        len = sqrt(u[0] * u[0] + u[1] * u[1]);
        u[0] /= len; u[1] /= len;
        nout[0] = u[1]; nout[1] = -u[0];
        if (fabs(beta) < 1e-3) break;
    }
    return r;
}

/* Facade likelihood of an outline: share of the points just outside it whose height differs
 * from the region's plane by more than step_height (0.7 when nothing is outside). */
static double psimp__seg_outline_likelihood(const psimp__seg_run *R, psimp_index reg, const double *c, const double *u,
                                            const double *nout, double e, double ta, double tb, double *outside)
{
    const psimp_detected_plane *P = &R->pl->planes[reg];
    const psimp__seg_grid *g = &R->all;
    const double *xyz = R->cloud->xyz;
    double D = R->band, bx[4], pa[2], pb[2], nz = P->plane.nz, dl = psimp__seg_local_d(R, &P->plane), tot = 0, steps = 0;
    size_t x0, y0, x1, y1, ix, iy, k;
    pa[0] = c[0] + ta * u[0] + e * nout[0]; pa[1] = c[1] + ta * u[1] + e * nout[1];
    pb[0] = c[0] + tb * u[0] + e * nout[0]; pb[1] = c[1] + tb * u[1] + e * nout[1];
    bx[0] = (pa[0] < pb[0] ? pa[0] : pb[0]) - D; bx[2] = (pa[0] > pb[0] ? pa[0] : pb[0]) + D;
    bx[1] = (pa[1] < pb[1] ? pa[1] : pb[1]) - D; bx[3] = (pa[1] > pb[1] ? pa[1] : pb[1]) + D;
    *outside = 0.0;
    psimp__seg_grid_range(g, bx[0], bx[1], bx[2], bx[3], &x0, &y0, &x1, &y1);
    for (iy = y0; iy <= y1; ++iy)
        for (ix = x0; ix <= x1; ++ix)
            for (k = g->start[iy * g->nx + ix]; k < g->start[iy * g->nx + ix + 1]; ++k) {
                size_t p = g->pts[k];
                double x = xyz[3 * p] - R->ref[0], y = xyz[3 * p + 1] - R->ref[1], z = xyz[3 * p + 2] - R->ref[2];
                double t = (x - c[0]) * u[0] + (y - c[1]) * u[1], s = (x - c[0]) * nout[0] + (y - c[1]) * nout[1] - e;
                double zp;
                if (t < ta || t > tb || s < 0.5 * R->spacing || s > D || R->pl->labels[p] == (int32_t)reg) continue;
                *outside += 1.0;
                if (fabs(nz) < 0.1) continue;
                zp = -(P->plane.nx * x + P->plane.ny * y + dl) / nz;
                tot += 1.0;
                if (fabs(z - zp) > R->step) steps += 1.0;
            }
    if (fabs(nz) < 0.1) return 0.5;
    return tot > 0.0 ? 0.2 + 0.7 * steps / tot : 0.7;
}

/* One simplified piece of a loop: fit, move to the edge, push. */
static psimp_result psimp__seg_piece(psimp__seg_run *R, const psimp__seg_grid *g, const psimp__seg_loop *L,
                                     size_t ia, size_t ib, psimp_index reg)
{
    double pa[2], pb[2], c[2], u[2], nout[2], ta, tb, lik, outside, expect;
    psimp_result r;
    psimp__seg_vertex(g, L->v[ia % L->n], &pa[0], &pa[1]);
    psimp__seg_vertex(g, L->v[ib % L->n], &pb[0], &pb[1]);
    if (sqrt((pb[0] - pa[0]) * (pb[0] - pa[0]) + (pb[1] - pa[1]) * (pb[1] - pa[1])) < R->minlen) return PSIMP_OK;
    if (!psimp__seg_fit_piece(R, g, L, ia, ib, c, u)) return PSIMP_OK;
    if (u[0] * (pb[0] - pa[0]) + u[1] * (pb[1] - pa[1]) < 0.0) { u[0] = -u[0]; u[1] = -u[1]; }
    {   /* a short piece's cells can be as deep as long: trust the chord beyond 20 degrees */
        double cx = pb[0] - pa[0], cy = pb[1] - pa[1], cl = sqrt(cx * cx + cy * cy);
        if ((u[0] * cx + u[1] * cy) < 0.94 * cl) { u[0] = cx / cl; u[1] = cy / cl; }
    }
    nout[0] = u[1]; nout[1] = -u[0]; /* inside is on the left */
    r = psimp__seg_to_edge(R, g, c, u, nout, pa, pb);
    if (r != PSIMP_OK) return r;
    if (u[0] * (pb[0] - pa[0]) + u[1] * (pb[1] - pa[1]) < 0.94 * sqrt((pb[0] - pa[0]) * (pb[0] - pa[0]) + (pb[1] - pa[1]) * (pb[1] - pa[1])))
        return PSIMP_OK; /* the edge refit turned away from the outline: not a straight piece */
    /* the outline's corners are cell corners: half a cell more at each end (the kinetic
     * partition extends segments anyway, a short one loses its corner) */
    ta = (pa[0] - c[0]) * u[0] + (pa[1] - c[1]) * u[1] - 0.5 * g->cell;
    tb = (pb[0] - c[0]) * u[0] + (pb[1] - c[1]) * u[1] + 0.5 * g->cell;
    if (tb - ta < R->minlen) return PSIMP_OK;
    lik = psimp__seg_outline_likelihood(R, reg, c, u, nout, 0.0, ta, tb, &outside);
    /* the region meets the data extent (nothing beyond it: the scan ends): not a building edge */
    expect = (tb - ta) * (R->band - 0.5 * R->spacing) / (R->spacing * R->spacing);
    if (outside < 0.05 * expect) return PSIMP_OK;
    return psimp__seg_push(R, c[0] + ta * u[0], c[1] + ta * u[1], c[0] + tb * u[0], c[1] + tb * u[1],
                           PSIMP_SEGMENT_BOUNDARY, lik, reg, PSIMP_NONE);
}

/* Occupancy of the region grid in R->flags: occupied cells, plus empty cells with at least
 * three occupied side neighbours (one-cell holes of the sampling are not outlines). */
static void psimp__seg_occupancy(const psimp__seg_grid *g, unsigned char *flags)
{
    size_t c, cells = g->nx * g->ny;
    for (c = 0; c < cells; ++c) flags[c] = psimp__seg_occ(g, c) ? (unsigned char)PSIMP__SEG_OCC : 0;
    for (c = g->nx; c + g->nx < cells; ++c) {
        int nb;
        if (flags[c] || c % g->nx == 0 || c % g->nx == g->nx - 1) continue;
        nb = psimp__seg_occ(g, c - 1) + psimp__seg_occ(g, c + 1) + psimp__seg_occ(g, c - g->nx) + psimp__seg_occ(g, c + g->nx);
        if (nb >= 3) flags[c] = 2 * PSIMP__SEG_OCC; /* marked apart first: the rule reads counts only */
    }
    for (c = 0; c < cells; ++c) if (flags[c]) flags[c] = (unsigned char)PSIMP__SEG_OCC;
}

/* 1 when the loop's box is at least `size` wide or high. */
static int psimp__seg_loop_big(const psimp__seg_grid *g, const psimp__seg_loop *L, double size)
{
    size_t i, w = g->nx + 1, x0 = L->v[0] % w, x1 = x0, y0 = L->v[0] / w, y1 = y0;
    for (i = 1; i < L->n; ++i) {
        size_t x = L->v[i] % w, y = L->v[i] / w;
        if (x < x0) x0 = x;
        if (x > x1) x1 = x;
        if (y < y0) y0 = y;
        if (y > y1) y1 = y;
    }
    return (double)(x1 - x0) * g->cell >= size || (double)(y1 - y0) * g->cell >= size;
}

/* Outlines of region reg: occupancy grid, loops, simplification, pieces. Regions of fewer than
 * min_outline points (about (2 min_length)^2 / 2 of area) and loops smaller than two minimum
 * lengths across (specks, small holes) give none. */
static psimp_result psimp__seg_outline(psimp__seg_run *R, psimp_index reg, psimp__seg_loop *L)
{
    static const int dx[4] = {0, 1, 0, -1}, dy[4] = {-1, 0, 1, 0};
    psimp__seg_grid g;
    size_t cells, c, lo = R->rstart[reg], n = R->rstart[reg + 1] - lo, b;
    psimp_result r;
    int s;
    if (n < R->min_outline) return PSIMP_OK;
    r = psimp__seg_grid_build(R, &g, R->rpts + lo, n, R->rbox + 4 * (size_t)reg, R->cell);
    cells = g.nx * g.ny;
    if (r == PSIMP_OK) r = psimp__seg_need_flags(R, cells);
    if (r == PSIMP_OK) psimp__seg_occupancy(&g, R->flags);
    for (c = 0; r == PSIMP_OK && c < cells; ++c) {
        if (!(R->flags[c] & PSIMP__SEG_OCC)) continue;
        if (c < g.nx || c >= cells - g.nx || c % g.nx == 0 || c % g.nx == g.nx - 1) continue; /* defensive */
        for (s = 0; s < 4 && r == PSIMP_OK; ++s) {
            size_t nb = (size_t)((ptrdiff_t)c + dx[s] + dy[s] * (ptrdiff_t)g.nx);
            if ((R->flags[nb] & PSIMP__SEG_OCC) || (R->flags[c] & (1u << s))) continue;
            r = psimp__seg_trace(R->ctx, &g, R->flags, c, s, L);
            if (r != PSIMP_OK || !psimp__seg_loop_big(&g, L, 2.0 * R->minlen)) continue;
            r = psimp__seg_simplify(R->ctx, &g, L, R->tol);
            for (b = 0; r == PSIMP_OK && b < L->nb; ++b)
                r = psimp__seg_piece(R, &g, L, L->brk[b], b + 1 < L->nb ? L->brk[b + 1] : L->n, reg);
        }
    }
    psimp__seg_grid_free(R->ctx, &g);
    return r;
}

/* ---- regularization and merging (our decision beyond the paper) ---- */

#define PSIMP__SEG_REG_MAX 8000   /* more segments: no regularization (the pair loops are quadratic) */
#define PSIMP__SEG_PI 3.14159265358979323846

static int psimp__seg_find(psimp_index *par, psimp_index i)
{
    while (par[i] != i) { par[i] = par[par[i]]; i = par[i]; }
    return (int)i;
}

/* Distance between two 2D segments (0 when they cross). */
static double psimp__seg_dist(const psimp_segment2 *a, const psimp_segment2 *b)
{
    const psimp_segment2 *s[2];
    double best = 1e300, d1, d2, d3, d4;
    int k;
    s[0] = a; s[1] = b;
    d1 = (a->x1 - a->x0) * (b->y0 - a->y0) - (a->y1 - a->y0) * (b->x0 - a->x0);
    d2 = (a->x1 - a->x0) * (b->y1 - a->y0) - (a->y1 - a->y0) * (b->x1 - a->x0);
    d3 = (b->x1 - b->x0) * (a->y0 - b->y0) - (b->y1 - b->y0) * (a->x0 - b->x0);
    d4 = (b->x1 - b->x0) * (a->y1 - b->y0) - (b->y1 - b->y0) * (a->x1 - b->x0);
    if (d1 * d2 < 0.0 && d3 * d4 < 0.0) return 0.0;
    for (k = 0; k < 4; ++k) {
        const psimp_segment2 *g = s[k / 2 ? 0 : 1], *p = s[k / 2];
        double px = (k & 1) ? p->x1 : p->x0, py = (k & 1) ? p->y1 : p->y0;
        double vx = g->x1 - g->x0, vy = g->y1 - g->y0, l2 = vx * vx + vy * vy, t, dx, dy;
        t = l2 > 0.0 ? ((px - g->x0) * vx + (py - g->y0) * vy) / l2 : 0.0;
        t = t < 0.0 ? 0.0 : t > 1.0 ? 1.0 : t;
        dx = px - g->x0 - t * vx; dy = py - g->y0 - t * vy;
        if (dx * dx + dy * dy < best) best = dx * dx + dy * dy;
    }
    return sqrt(best);
}

typedef struct psimp__seg_key { psimp_index comp; double len; psimp_index i; } psimp__seg_key;

static int psimp__seg_cmp_key(const void *a, const void *b, void *ctx)
{
    const psimp__seg_key *x = PSIMP__CAST(const psimp__seg_key *, a), *y = PSIMP__CAST(const psimp__seg_key *, b);
    (void)ctx;
    if (x->comp != y->comp) return x->comp < y->comp ? -1 : 1;
    if (x->len != y->len) return x->len > y->len ? -1 : 1;
    return x->i < y->i ? -1 : x->i > y->i ? 1 : 0;
}

/* Angle of segment i modulo 90 degrees, in [0, pi/2). */
static double psimp__seg_ang90(const psimp_segment2 *s)
{
    double a = atan2(s->y1 - s->y0, s->x1 - s->x0);
    a = fmod(a, 0.5 * PSIMP__SEG_PI);
    if (a < 0.0) a += 0.5 * PSIMP__SEG_PI;
    return a;
}

static double psimp__seg_adiff90(double a, double b)
{
    double d = fabs(a - b);
    return d > 0.25 * PSIMP__SEG_PI ? 0.5 * PSIMP__SEG_PI - d : d;
}

/* Rotates segment s about its midpoint onto the line direction theta or theta + 90 degrees,
 * whichever is nearer; both use the same (cos, sin) pair so orthogonality is exact. */
static void psimp__seg_snap(psimp_segment2 *s, double ct, double st)
{
    double mx = 0.5 * (s->x0 + s->x1), my = 0.5 * (s->y0 + s->y1), vx = s->x1 - s->x0, vy = s->y1 - s->y0;
    double h = 0.5 * sqrt(vx * vx + vy * vy), ux, uy;
    if (fabs(vx * ct + vy * st) >= fabs(vy * ct - vx * st)) { ux = ct; uy = st; } else { ux = -st; uy = ct; }
    if (vx * ux + vy * uy < 0.0) { ux = -ux; uy = -uy; }
    s->x0 = mx - h * ux; s->y0 = my - h * uy; s->x1 = mx + h * ux; s->y1 = my + h * uy;
}

/* Groups segments closer than `link` (buildings), then within each group greedily clusters
 * directions modulo 90 degrees around the longest unassigned segment (within `snap` radians),
 * and snaps each member to the cluster's length-weighted mean direction. */
static psimp_result psimp__seg_regularize(psimp__seg_run *R, size_t n, double link, double snap)
{
    psimp_segment2 *S = R->out->segments;
    psimp_index *par = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, n ? n : 1, sizeof(psimp_index)));
    psimp__seg_key *key = PSIMP__CAST(psimp__seg_key *, psimp__alloc_array(R->ctx, n ? n : 1, sizeof(psimp__seg_key)));
    unsigned char *done = PSIMP__CAST(unsigned char *, psimp__calloc_array(R->ctx, n ? n : 1, 1));
    psimp_result r = PSIMP_OK;
    size_t i, j, a, b;
    int pass;
    if (!par || !key || !done) { r = PSIMP_ERR_OUT_OF_MEMORY; goto out; }
    for (i = 0; i < n; ++i) par[i] = (psimp_index)i;
    for (i = 0; i < n; ++i)
        for (j = i + 1; j < n; ++j)
            if (psimp__seg_dist(&S[i], &S[j]) < link) {
                int ri = psimp__seg_find(par, (psimp_index)i), rj = psimp__seg_find(par, (psimp_index)j);
                if (ri != rj) par[ri > rj ? ri : rj] = (psimp_index)(ri < rj ? ri : rj);
            }
    for (i = 0; i < n; ++i) {
        key[i].comp = (psimp_index)psimp__seg_find(par, (psimp_index)i);
        key[i].len = sqrt((S[i].x1 - S[i].x0) * (S[i].x1 - S[i].x0) + (S[i].y1 - S[i].y0) * (S[i].y1 - S[i].y0));
        key[i].i = (psimp_index)i;
    }
    if ((r = psimp__sort(R->ctx, key, n, sizeof *key, psimp__seg_cmp_key, NULL)) != PSIMP_OK) goto out;
    for (a = 0; a < n; a = b) {
        double wmax = 0.0;
        for (b = a; b < n && key[b].comp == key[a].comp; ++b) {}
        for (i = a; i < b; ++i) {
            double t0, sc = 0.0, ss = 0.0, th, ct, st, w = 0.0;
            if (done[i]) continue;
            t0 = psimp__seg_ang90(&S[key[i].i]);
            for (pass = 0; pass < 2; ++pass) { /* members around the seed, then around their mean */
                sc = ss = w = 0.0;
                for (j = i; j < b; ++j) {
                    double aj;
                    if (done[j]) continue;
                    aj = psimp__seg_ang90(&S[key[j].i]);
                    if (psimp__seg_adiff90(aj, t0) > snap) continue;
                    sc += key[j].len * cos(4.0 * aj); ss += key[j].len * sin(4.0 * aj);
                    w += key[j].len;
                }
                th = 0.25 * atan2(ss, sc);
                if (th < 0.0) th += 0.5 * PSIMP__SEG_PI;
                if (pass == 0) t0 = th;
            }
            if (w > wmax) wmax = w; /* the first cluster (longest seed) is nearly always the heaviest */
            ct = cos(th); st = sin(th);
            for (j = i; j < b; ++j) {
                if (done[j] || psimp__seg_adiff90(psimp__seg_ang90(&S[key[j].i]), t0) > snap) continue;
                done[j] = 1;
                psimp__seg_snap(&S[key[j].i], ct, st);
                /* a short outline piece off every main direction of its building is a corner cut
                 * of the occupancy tracing, not an edge: dropped (provenance -1, compacted later) */
                if (w < 0.2 * wmax && key[j].len < R->cut && R->out->provenance[key[j].i] == PSIMP_SEGMENT_BOUNDARY)
                    R->out->provenance[key[j].i] = -1;
            }
        }
    }
out:
    psimp__free(R->ctx, par, (n ? n : 1) * sizeof(psimp_index));
    psimp__free(R->ctx, key, (n ? n : 1) * sizeof(psimp__seg_key));
    psimp__free(R->ctx, done, n ? n : 1);
    return r;
}

/* Merges j into i when they are parallel (within 2 degrees), j's ends lie within `dist` of i's
 * line and their extents overlap or touch: one segment over the union, at the length-weighted
 * mean offset, along the longer one's direction. Returns 1 if merged. */
static int psimp__seg_try_merge(psimp__seg_run *R, size_t i, size_t j, double dist)
{
    psimp_segment_set *o = R->out;
    psimp_segment2 *A = &o->segments[i], *B = &o->segments[j];
    double ax = A->x1 - A->x0, ay = A->y1 - A->y0, bx = B->x1 - B->x0, by = B->y1 - B->y0;
    double la = sqrt(ax * ax + ay * ay), lb = sqrt(bx * bx + by * by), ux, uy, nx, ny, ox, oy;
    double ta0, ta1, tb0, tb1, ea, eb, e, lo, hi, tmp;
    int refb = lb > la;
    if (!(la > 0.0) || !(lb > 0.0)) return 0;
    if (fabs(ax * by - ay * bx) > sin(2.0 * PSIMP__SEG_PI / 180.0) * la * lb) return 0;
    if (refb) { ux = bx / lb; uy = by / lb; } else { ux = ax / la; uy = ay / la; }
    nx = -uy; ny = ux;
    ox = A->x0; oy = A->y0; /* local origin: UTM magnitudes */
    ta0 = 0.0; ta1 = ax * ux + ay * uy;
    tb0 = (B->x0 - ox) * ux + (B->y0 - oy) * uy; tb1 = (B->x1 - ox) * ux + (B->y1 - oy) * uy;
    ea = 0.5 * (ax * nx + ay * ny);
    {
        double e0 = (B->x0 - ox) * nx + (B->y0 - oy) * ny, e1 = (B->x1 - ox) * nx + (B->y1 - oy) * ny;
        if (fabs(e0 - ea) > dist || fabs(e1 - ea) > dist || fabs(-ea) > dist) return 0;
        if (fabs(ax * nx + ay * ny) > dist) return 0;
        eb = 0.5 * (e0 + e1);
    }
    if (ta0 > ta1) { tmp = ta0; ta0 = ta1; ta1 = tmp; }
    if (tb0 > tb1) { tmp = tb0; tb0 = tb1; tb1 = tmp; }
    if (tb0 > ta1 + R->spacing || ta0 > tb1 + R->spacing) return 0;
    e = (la * ea + lb * eb) / (la + lb);
    lo = ta0 < tb0 ? ta0 : tb0; hi = ta1 > tb1 ? ta1 : tb1;
    if (refb) { /* keep the longer one's provenance and planes */
        o->provenance[i] = o->provenance[j];
        o->planes[2 * i] = o->planes[2 * j]; o->planes[2 * i + 1] = o->planes[2 * j + 1];
    }
    if (o->facade_likelihood[j] > o->facade_likelihood[i]) o->facade_likelihood[i] = o->facade_likelihood[j];
    A->x0 = ox + lo * ux + e * nx; A->y0 = oy + lo * uy + e * ny;
    A->x1 = ox + hi * ux + e * nx; A->y1 = oy + hi * uy + e * ny;
    return 1;
}

/* Merges near-collinear overlapping segments of [0, n) (see above) and compacts the set. */
static psimp_result psimp__seg_merge_all(psimp__seg_run *R, size_t n, double dist)
{
    psimp_segment_set *o = R->out;
    size_t i, j, w, tail = o->count - n;
    unsigned char *dead = PSIMP__CAST(unsigned char *, psimp__calloc_array(R->ctx, n ? n : 1, 1));
    if (!dead) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < n; ++i) if (o->provenance[i] < 0) dead[i] = 1;
    for (i = 0; i < n; ++i) {
        int again = 1, rounds = 0;
        if (dead[i]) continue;
        while (again && rounds++ < 64) {
            again = 0;
            for (j = i + 1; j < n; ++j)
                if (!dead[j] && psimp__seg_try_merge(R, i, j, dist)) {
                    dead[j] = 1;
                    again = 1;
                }
        }
    }
    for (i = 0, w = 0; i < o->count; ++i) {
        if (i < n && (dead[i] || o->provenance[i] < 0)) continue;
        o->segments[w] = o->segments[i]; o->provenance[w] = o->provenance[i];
        o->facade_likelihood[w] = o->facade_likelihood[i];
        o->planes[2 * w] = o->planes[2 * i]; o->planes[2 * w + 1] = o->planes[2 * i + 1];
        w++;
    }
    (void)tail;
    o->count = w;
    psimp__free(R->ctx, dead, n ? n : 1);
    return PSIMP_OK;
}

PSIMP_API psimp_segment_options psimp_segment_options_default(void)
{
    psimp_segment_options o;
    memset(&o, 0, sizeof o);
    return o;
}

PSIMP_API void psimp_segment_set_free(psimp_segment_set *s)
{
    if (!s) return;
    psimp__free(s->alloc_ctx, s->segments, s->count * sizeof(psimp_segment2));
    psimp__free(s->alloc_ctx, s->provenance, s->count * sizeof(int));
    psimp__free(s->alloc_ctx, s->facade_likelihood, s->count * sizeof(double));
    psimp__free(s->alloc_ctx, s->planes, s->count * 2 * sizeof(psimp_index));
    s->segments = NULL; s->provenance = NULL; s->facade_likelihood = NULL; s->planes = NULL;
    s->count = 0;
}

/* Scales from the options, else from the spacing recorded by the plane detection. */
static void psimp__seg_scales(psimp__seg_run *R)
{
    const psimp_segment_options *o = R->opt;
    double s = o->spacing > 0.0 ? o->spacing : R->pl->spacing, pa;
    if (!(s > 0.0) && R->cloud->count > 1) { /* planes made elsewhere: 2.5D guess from the xy box */
        double b[4] = {1e300, 1e300, -1e300, -1e300};
        size_t i;
        for (i = 0; i < R->cloud->count; ++i) {
            double x = R->cloud->xyz[3 * i], y = R->cloud->xyz[3 * i + 1];
            if (x < b[0]) b[0] = x;
            if (y < b[1]) b[1] = y;
            if (x > b[2]) b[2] = x;
            if (y > b[3]) b[3] = y;
        }
        s = sqrt((b[2] - b[0]) * (b[3] - b[1]) / (double)R->cloud->count);
    }
    if (!(s > 0.0) || !psimp__isfinite(s)) s = 0.1;
    R->spacing = s;
    R->tau = o->support_distance > 0.0 ? o->support_distance : 3.0 * s;
    R->gap = o->gap > 0.0 ? o->gap : 4.0 * s;
    R->minlen = o->min_length > 0.0 ? o->min_length : 4.0 * s;
    pa = o->parallel_angle > 0.0 ? o->parallel_angle : 8.0;
    R->par_cos = cos(pa * 3.14159265358979323846 / 180.0);
    R->cell = o->boundary_cell > 0.0 ? o->boundary_cell : 1.5 * s;
    R->tol = o->boundary_tolerance > 0.0 ? o->boundary_tolerance : 2.0 * R->cell;
    R->step = o->step_height > 0.0 ? o->step_height : 1.0;
    R->band = 2.0 * R->cell > 3.0 * s ? 2.0 * R->cell : 3.0 * s;
    R->min_outline = o->min_outline_points ? o->min_outline_points : 32;
    R->link = 4.0 * s > 1.0 ? 4.0 * s : 1.0;
    R->cut = 5.0 > 12.0 * s ? 5.0 : 12.0 * s;
    R->snap = (o->snap_angle > 0.0 ? o->snap_angle : 8.0) * 3.14159265358979323846 / 180.0;
}

/* Points of each region (counting sort by label), region boxes, the reference point. */
static psimp_result psimp__seg_regions(psimp__seg_run *R)
{
    const psimp_planes *P = R->pl;
    const double *xyz = R->cloud->xyz;
    size_t n = R->cloud->count, np = P->plane_count, i, assigned = 0;
    for (i = 0; i < 3 * n; ++i) if (!psimp__isfinite(xyz[i])) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < n; ++i) { R->ref[0] += xyz[3 * i]; R->ref[1] += xyz[3 * i + 1]; R->ref[2] += xyz[3 * i + 2]; }
    for (i = 0; i < 3 && n; ++i) R->ref[i] /= (double)n;
    R->rstart = PSIMP__CAST(psimp_index *, psimp__calloc_array(R->ctx, np + 1, sizeof(psimp_index)));
    R->rbox = PSIMP__CAST(double *, psimp__alloc_array(R->ctx, np + 1, 4 * sizeof(double)));
    if (!R->rstart || !R->rbox) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < np; ++i) { R->rbox[4 * i] = R->rbox[4 * i + 1] = 1e300; R->rbox[4 * i + 2] = R->rbox[4 * i + 3] = -1e300; }
    for (i = 0; i < n; ++i) {
        int32_t l = P->labels[i];
        double x = xyz[3 * i] - R->ref[0], y = xyz[3 * i + 1] - R->ref[1];
        double *b;
        if (l < 0) continue;
        if ((size_t)l >= np) return PSIMP_ERR_INVALID_ARGUMENT;
        R->rstart[l + 1]++;
        assigned++;
        b = R->rbox + 4 * (size_t)l;
        if (x < b[0]) b[0] = x;
        if (y < b[1]) b[1] = y;
        if (x > b[2]) b[2] = x;
        if (y > b[3]) b[3] = y;
    }
    for (i = 0; i < np; ++i) R->rstart[i + 1] += R->rstart[i];
    R->rpts = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, assigned ? assigned : 1, sizeof(psimp_index)));
    if (!R->rpts) return PSIMP_ERR_OUT_OF_MEMORY;
    R->nrpts = assigned ? assigned : 1;
    for (i = 0; i < n; ++i) if (P->labels[i] >= 0) R->rpts[R->rstart[P->labels[i]]++] = (psimp_index)i;
    for (i = np; i > 0; --i) R->rstart[i] = R->rstart[i - 1];
    R->rstart[0] = 0;
    return PSIMP_OK;
}

static int psimp__seg_progress(const psimp__seg_run *R, double f)
{
    return R->opt->progress && R->opt->progress(R->opt->progress_user, "segments", f) != 0;
}

/* Intersections, facades, outlines, footprints, in that order. */
static psimp_result psimp__seg_all(psimp__seg_run *R)
{
    const psimp_planes *P = R->pl;
    size_t i, np = P->plane_count, steps = P->adjacency_count + 2 * np + 1, done = 0;
    double box[4] = {1e300, 1e300, -1e300, -1e300};
    psimp__seg_loop L;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < R->cloud->count; ++i) {
        double x = R->cloud->xyz[3 * i] - R->ref[0], y = R->cloud->xyz[3 * i + 1] - R->ref[1];
        if (x < box[0]) box[0] = x;
        if (y < box[1]) box[1] = y;
        if (x > box[2]) box[2] = x;
        if (y > box[3]) box[3] = y;
    }
    r = psimp__seg_grid_build(R, &R->all, NULL, R->cloud->count, box, 4.0 * R->spacing > 1.0 ? 4.0 * R->spacing : 1.0);
    for (i = 0; r == PSIMP_OK && i < P->adjacency_count; ++i, ++done) {
        if ((done & 255u) == 0 && psimp__seg_progress(R, (double)done / (double)steps)) return PSIMP_ERR_CANCELLED;
        if (P->adjacency[2 * i] >= np || P->adjacency[2 * i + 1] >= np) return PSIMP_ERR_INVALID_ARGUMENT;
        r = psimp__seg_pair(R, P->adjacency[2 * i], P->adjacency[2 * i + 1]);
    }
    for (i = 0; r == PSIMP_OK && i < np; ++i, ++done)
        if (P->planes[i].kind == PSIMP_PLANE_VERTICAL) r = psimp__seg_facade(R, (psimp_index)i);
    memset(&L, 0, sizeof L);
    for (i = 0; r == PSIMP_OK && !R->opt->no_boundaries && i < np; ++i, ++done) {
        if ((done & 15u) == 0 && psimp__seg_progress(R, (double)done / (double)steps)) { r = PSIMP_ERR_CANCELLED; break; }
        if (P->planes[i].kind != PSIMP_PLANE_VERTICAL) r = psimp__seg_outline(R, (psimp_index)i, &L);
    }
    psimp__seg_loop_free(R->ctx, &L);
    if (r == PSIMP_OK && !R->opt->no_regularize && R->out->count <= PSIMP__SEG_REG_MAX) {
        size_t n = R->out->count;
        double md = R->spacing < 0.1 ? 0.1 : R->spacing > 0.3 ? 0.3 : R->spacing;
        r = psimp__seg_regularize(R, n, R->link, R->snap);
        if (r == PSIMP_OK) r = psimp__seg_merge_all(R, n, md);
    }
    for (i = 0; r == PSIMP_OK && i < R->opt->footprint_count; ++i) {
        const psimp_segment2 *f = &R->opt->footprints[i];
        r = psimp__seg_push(R, f->x0 - R->ref[0], f->y0 - R->ref[1], f->x1 - R->ref[0], f->y1 - R->ref[1],
                            PSIMP_SEGMENT_FOOTPRINT, 1.0, PSIMP_NONE, PSIMP_NONE);
    }
    if (r == PSIMP_OK && psimp__seg_progress(R, 1.0)) r = PSIMP_ERR_CANCELLED;
    return r;
}

/* Shrinks an output array from `cap` to `count` elements so the free sizes are exact. */
static psimp_result psimp__seg_shrink(void *ctx, void **p, size_t cap, size_t count, size_t elem)
{
    void *q;
    if (cap == count || !*p) return PSIMP_OK;
    if (count == 0) { psimp__free(ctx, *p, cap * elem); *p = NULL; return PSIMP_OK; }
    q = psimp__realloc(ctx, *p, cap * elem, count * elem);
    if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
    *p = q;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_segments_extract(const psimp_pointcloud *cloud, const psimp_planes *planes,
                                              const psimp_segment_options *opt, psimp_segment_set *out)
{
    psimp_segment_options defaults = psimp_segment_options_default();
    psimp__seg_run R;
    psimp_result r;
    size_t n;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    if (!opt) opt = &defaults;
    out->alloc_ctx = opt->alloc_ctx;
    if (!cloud || !planes || (cloud->count && !cloud->xyz) || planes->point_count != cloud->count ||
        (cloud->count && !planes->labels) || (planes->plane_count && !planes->planes) ||
        (planes->adjacency_count && !planes->adjacency) || (opt->footprint_count && !opt->footprints) ||
        opt->support_distance < 0.0 || opt->gap < 0.0 || opt->min_length < 0.0 || opt->spacing < 0.0)
        return PSIMP_ERR_INVALID_ARGUMENT;
    if (cloud->count >= (size_t)PSIMP_NONE || planes->plane_count >= (size_t)INT32_MAX) return PSIMP_ERR_TOO_LARGE;
    memset(&R, 0, sizeof R);
    R.cloud = cloud; R.pl = planes; R.opt = opt; R.ctx = opt->alloc_ctx; R.out = out;
    psimp__seg_scales(&R);
    r = psimp__seg_regions(&R);
    if (r == PSIMP_OK) r = psimp__seg_all(&R);
    n = out->count;
    if (r == PSIMP_OK) r = psimp__seg_shrink(R.ctx, (void **)(void *)&out->segments, R.cap[0], n, sizeof(psimp_segment2));
    if (r == PSIMP_OK) R.cap[0] = n;
    if (r == PSIMP_OK) r = psimp__seg_shrink(R.ctx, (void **)(void *)&out->provenance, R.cap[1], n, sizeof(int));
    if (r == PSIMP_OK) R.cap[1] = n;
    if (r == PSIMP_OK) r = psimp__seg_shrink(R.ctx, (void **)(void *)&out->facade_likelihood, R.cap[2], n, sizeof(double));
    if (r == PSIMP_OK) R.cap[2] = n;
    if (r == PSIMP_OK) r = psimp__seg_shrink(R.ctx, (void **)(void *)&out->planes, R.cap[3], 2 * n, sizeof(psimp_index));
    if (r == PSIMP_OK) R.cap[3] = 2 * n;
    psimp__free(R.ctx, R.rstart, (planes->plane_count + 1) * sizeof(psimp_index));
    psimp__free(R.ctx, R.rbox, (planes->plane_count + 1) * 4 * sizeof(double));
    psimp__free(R.ctx, R.rpts, R.nrpts * sizeof(psimp_index));
    psimp__seg_grid_free(R.ctx, &R.all);
    psimp__free(R.ctx, R.buf, R.buf_cap * sizeof(double));
    psimp__free(R.ctx, R.flags, R.flags_cap);
    if (r != PSIMP_OK) { /* free with the capacities actually held */
        psimp__free(R.ctx, out->segments, R.cap[0] * sizeof(psimp_segment2));
        psimp__free(R.ctx, out->provenance, R.cap[1] * sizeof(int));
        psimp__free(R.ctx, out->facade_likelihood, R.cap[2] * sizeof(double));
        psimp__free(R.ctx, out->planes, R.cap[3] * sizeof(psimp_index));
        memset(out, 0, sizeof *out);
        out->alloc_ctx = opt->alloc_ctx;
    }
    return r;
}
