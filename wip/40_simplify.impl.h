/* =========================================================================
 * >>simplify   Energy, Riemannian gradient, robust reductions (paper 6, A)  [impl]
 * =========================================================================
 * Per round (Algorithm 1): build the terms from the partition, descend with alpha_k = alpha0 r^k,
 * then decide reductions and rebuild the partition. Decisions where the paper is silent:
 * - alpha restarts at alpha0 after a whole descent (read literally the pseudo-code never resets
 *   it); a descent also stops early, keeping alpha, when collapsed edges block lines (their point
 *   fusions are due); the algorithm ends after a whole descent followed by no reduction.
 * - triplets come from edges: an edge on line i from a vertex on lines {i, j..} to one on {i, k..}
 *   gives (i, j, k) (linear in size; all pairs along a line would be quadratic), plus (line0,
 *   line1, m) for every extra line m of a vertex; triplets and pairs are sets; box lines take part
 *   but never move and carry no fidelity.
 * - guarded descent: a step turns a line by at most alpha_max / 4 and moves it by at most
 *   epsilon / 4; a line whose step would invert an edge by more than fuse_p, make a corner reflex
 *   or lift a fused point off it retries with half its step (six times, then no step), each retry
 *   checked only around the lines it moved; a final O(n) check per step gives no step to the lines
 *   of anything still invalid (so a descent never leaves the partition invalid, which used to undo
 *   whole rounds on large scenes); a line that is an extra line of fused points is refitted
 *   through them after each step (projection).
 * - reductions: the |det| < eta triplets are classified as in appendix A; besides, edges shorter
 *   than fuse_p = min(d_p, 1e-6) and lines within d_l at a common vertex are fused directly (the
 *   conditions the eta test proves, tested directly, since |det| < 1e-16 is at rounding level).
 *   (b2) never moves a vertex of a convex partition out of the disk (the guard stops it first):
 *   counted, no change. Merges use union-find; the paper's stack runs in passes until two lines
 *   share at most one vertex (points or lines fused, whichever is closer) and no two vertices of a
 *   line are within fuse_p. The partition is then rebuilt from the face cycles (collapsed edges,
 *   dead vertices, spikes and empty faces dropped; edges split at the vertices of their line;
 *   twins, vertex pairs and coordinates recomputed; extra lines refitted through fused points).
 *   A merged line keeps the coordinates of its heavier part (the box line if any), M_f = M_i +
 *   M_j and the union of the segments. A rebuilt partition with invalid spots is redone with the
 *   first decisions near them locked out (up to 8 times); if psimp_partition_check still fails,
 *   the round's merges are undone. */

/* Fused points must stay fused far below the check tolerance: a flat corner next to a vertex that
 * is r off one of its lines bends by r / edge length, and the check allows 1e-9 rad. */
#define PSIMP__SIMPLIFY_CONCURRENT 1e-12
/* A descent makes at least this many steps before an early stop (large scenes always have some
 * edge collapsing somewhere). */
#define PSIMP__SIMPLIFY_MIN_STEPS 16
/* The descent may shorten an edge to zero but never invert it: an inverted edge is invalid as it
 * is, so its fusion would be forced, and a forced fusion that breaks something nearby could not
 * be left out of the round (the local fallback needs every first decision to be optional). */

/* A line that breaks something halves its step this many times before it stays put this step:
 * (more tries cost time and did not help on the bench scenes). */
#ifndef PSIMP__SIMPLIFY_HALVINGS
#define PSIMP__SIMPLIFY_HALVINGS 6
#endif

typedef struct psimp__simplify_params {
    double lambda1, lambda2, epsilon, sin_amax, lmin2, alpha0, r, alpha_min, d_p, d_l, eta, radius;
    double fuse_p, fuse_l; /* direct tests: d_p capped at 1e-6, d_l */
    double max_turn, max_move; /* trust region of one line step (radians, normalized length) */
    int max_rounds;
} psimp__simplify_params;

PSIMP_API psimp_simplify_options psimp_simplify_options_default(void)
{
    psimp_simplify_options o;
    memset(&o, 0, sizeof(o));
    o.lambda1 = 0.6;
    o.lambda2 = 20.0;
    o.epsilon = 0.5;
    o.alpha_max = 5.0;
    o.l_min = 1.0;
    o.alpha0 = 0.5;
    o.r = 0.8;
    o.alpha_min = 1e-13;
    o.d_p = 1e-5;
    o.d_l = 1e-5;
    o.max_rounds = 400;
    return o;
}

PSIMP_API double psimp_simplify_eta(double d_p, double d_l, double radius)
{
    return d_p * d_l * d_l / (5.0 * (1.0 + radius * radius));
}

/* The one place where world-unit options become normalized-frame parameters (scale s: lengths
 * divide by s, E_world = s^2 E_normalized, so lambda1 / s and lambda2 / s^2). */
static psimp_result psimp__simplify_params_make(const psimp_simplify_options *o, const psimp_partition *p,
                                                psimp__simplify_params *pr)
{
    psimp_simplify_options d = psimp_simplify_options_default();
    double s = p->frame.scale, rad = 1.0, cx[2], cy[2];
    int i, j;
    if (!(s > 0.0) || !psimp__isfinite(s)) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!o) o = &d;
    if (!(o->lambda1 >= 0.0) || !(o->lambda2 >= 0.0) || !psimp__isfinite(o->lambda1) ||
        !psimp__isfinite(o->lambda2) || !psimp__isfinite(o->epsilon) || !psimp__isfinite(o->alpha_max) ||
        !psimp__isfinite(o->l_min) || !psimp__isfinite(o->alpha0) || !psimp__isfinite(o->r) ||
        !psimp__isfinite(o->alpha_min) || !psimp__isfinite(o->d_p) || !psimp__isfinite(o->d_l))
        return PSIMP_ERR_INVALID_ARGUMENT;
    pr->lambda1 = o->lambda1 / s;
    pr->lambda2 = o->lambda2 / (s * s);
    pr->epsilon = (o->epsilon > 0.0 ? o->epsilon : d.epsilon) / s;
    pr->sin_amax = sin((o->alpha_max > 0.0 ? o->alpha_max : d.alpha_max) * 3.14159265358979323846 / 180.0);
    pr->lmin2 = (o->l_min > 0.0 ? o->l_min : d.l_min) / s;
    pr->lmin2 *= pr->lmin2;
    pr->alpha0 = o->alpha0 > 0.0 ? o->alpha0 : d.alpha0;
    pr->r = (o->r > 0.0 && o->r < 1.0) ? o->r : d.r;
    pr->alpha_min = o->alpha_min > 0.0 ? o->alpha_min : d.alpha_min;
    pr->d_p = o->d_p > 0.0 ? o->d_p : d.d_p;
    pr->d_l = o->d_l > 0.0 ? o->d_l : d.d_l;
    pr->max_rounds = o->max_rounds > 0 ? o->max_rounds : d.max_rounds;
    /* R: the normalized box must fit the disk; it does for frames made as documented (R = 1) */
    cx[0] = (p->box[0] - p->frame.cx) / s; cx[1] = (p->box[2] - p->frame.cx) / s;
    cy[0] = (p->box[1] - p->frame.cy) / s; cy[1] = (p->box[3] - p->frame.cy) / s;
    for (i = 0; i < 2; ++i)
        for (j = 0; j < 2; ++j)
            if (sqrt(cx[i] * cx[i] + cy[j] * cy[j]) > rad) rad = sqrt(cx[i] * cx[i] + cy[j] * cy[j]);
    pr->radius = rad;
    pr->eta = psimp_simplify_eta(pr->d_p, pr->d_l, rad);
    /* A point fused at distance d moves its extra lines by about d when they are refitted through
     * it, and so the vertices those lines define: 1e-6 keeps that far below feature sizes, while
     * edges much shorter than that bend flat corners beyond the check's 1e-9 rad by rounding. */
    pr->fuse_p = pr->d_p < 1e-6 ? pr->d_p : 1e-6;
    /* a line fused within d_l moves the vertices defined by it, which stay exact (recomputed);
     * only vertices where it is an extra line would be left off it, and the rebuild checks
     * catch those (the fusion is then retried without them) */
    pr->fuse_l = pr->d_l;
    pr->max_turn = 0.25 * asin(pr->sin_amax);
    pr->max_move = 0.25 * pr->epsilon;
    return PSIMP_OK;
}

/* ---- one line: metric, gradient, step (eq. 10-12) ----------------------- */

PSIMP_API int psimp_simplify_line_gradient(psimp_line2 l, const double m[6], const double dv[3], double g[3])
{
    double a = l.a, b = l.b, A, B, C, det, d1, d2, g1, g2;
    int ok = 1;
    A = b * b * m[0] - 2.0 * a * b * m[1] + a * a * m[3]; /* u1 M u1, u1 = (-b, a, 0) */
    B = -b * m[2] + a * m[4];                             /* u1 M e3 */
    C = m[5];                                             /* e3 M e3 */
    d1 = -b * dv[0] + a * dv[1];                          /* D' = D U */
    d2 = dv[2];
    det = A * C - B * B;
    if (!(det > 1e-300 * (A * C > 1.0 ? A * C : 1.0)) || !psimp__isfinite(det)) {
        g1 = d1; g2 = d2; ok = 0;
    } else {
        g1 = (C * d1 - B * d2) / det;
        g2 = (A * d2 - B * d1) / det;
    }
    g[0] = -b * g1;
    g[1] = a * g1;
    g[2] = g2;
    return ok;
}

PSIMP_API psimp_line2 psimp_simplify_line_step(psimp_line2 l, const double g[3], double alpha)
{
    psimp_line2 r;
    r.a = l.a - alpha * g[0];
    r.b = l.b - alpha * g[1];
    r.c = l.c - alpha * g[2];
    return psimp_line2_normalize(r);
}

static double psimp__simplify_line_dist(const double *x, const double *y)
{
    double m = (x[0] - y[0]) * (x[0] - y[0]) + (x[1] - y[1]) * (x[1] - y[1]) + (x[2] - y[2]) * (x[2] - y[2]);
    double q = (x[0] + y[0]) * (x[0] + y[0]) + (x[1] + y[1]) * (x[1] + y[1]) + (x[2] + y[2]) * (x[2] + y[2]);
    return sqrt(m < q ? m : q);
}

static psimp_line2 psimp__simplify_L(const double *x)
{
    psimp_line2 l;
    l.a = x[0]; l.b = x[1]; l.c = x[2];
    return l;
}

PSIMP_API int psimp_simplify_classify(psimp_line2 li, psimp_line2 lj, psimp_line2 lk, double d_p, double d_l,
                                      double radius)
{
    double xi[3], xj[3], xk[3], ux, uy, vx, vy;
    psimp_point2 pij, pik;
    xi[0] = li.a; xi[1] = li.b; xi[2] = li.c;
    xj[0] = lj.a; xj[1] = lj.b; xj[2] = lj.c;
    xk[0] = lk.a; xk[1] = lk.b; xk[2] = lk.c;
    if (psimp__simplify_line_dist(xi, xj) < d_l) return PSIMP_REDUCE_LINES_IJ;
    if (psimp__simplify_line_dist(xi, xk) < d_l) return PSIMP_REDUCE_LINES_IK;
    if (psimp__simplify_line_dist(xj, xk) < d_l) return PSIMP_REDUCE_LINES_JK;
    pij = psimp_line2_meet(li, lj);
    pik = psimp_line2_meet(li, lk);
    if (pij.w != 0.0 && pik.w != 0.0) {
        ux = pij.x / pij.w; uy = pij.y / pij.w;
        vx = pik.x / pik.w; vy = pik.y / pik.w;
        if (psimp__isfinite(ux) && psimp__isfinite(uy) && psimp__isfinite(vx) && psimp__isfinite(vy) &&
            (ux - vx) * (ux - vx) + (uy - vy) * (uy - vy) < d_p * d_p)
            return PSIMP_REDUCE_POINTS;
    }
    if (pij.x * pij.x + pij.y * pij.y > radius * radius * pij.w * pij.w ||
        pik.x * pik.x + pik.y * pik.y > radius * radius * pik.w * pik.w)
        return PSIMP_REDUCE_OUTSIDE;
    return PSIMP_REDUCE_NONE;
}

/* ---- terms of the energy -------------------------------------------------- */

/* Per-round working state over the current partition (normalized frame). */
typedef struct psimp__simplify_work {
    void *ctx;
    size_t nl, nv, nh;
    double *L, *L0, *M, *D, *G, *P, *step;
    psimp_index *dest;       /* destination vertex of each half-edge */
    signed char *hsign;      /* +1 when the half-edge runs along its line's direction (b, -a) */
    unsigned char *mark;     /* lines touched by an invalid element (guard) */
    unsigned char *fixed;    /* box lines: they never move and carry no fidelity */
    psimp_index *vl_first;   /* vertex -> its distinct lines: vl[vl_first[v] .. vl_first[v + 1]) */
    psimp_index *vl;
    size_t vl_cap;
    psimp_index *tri;        /* 3 per triplet, sorted and unique */
    size_t ntri, tri_cap;
    psimp_index *pair;       /* 2 per pair */
    size_t npair, pair_cap;
    psimp_index *xl_first;   /* line -> vertices where it is an extra line (not line0/line1) */
    psimp_index *xl;
    size_t xl_cap;
    /* local guard: line -> vertices it defines, vertex -> incident half-edges */
    psimp_index *ld_first, *ld, *vh_first, *vh;
    size_t ld_cap, vh_cap;
    double *cur;             /* fraction of its step each line takes */
    psimp_index *mlist, *clist, *clist2, *vlist; /* marked lines, changed lines, touched vertices */
    size_t nm;
    unsigned *lstamp, *vstamp;
    unsigned stamp;
} psimp__simplify_work;

static void psimp__simplify_work_free(psimp__simplify_work *w)
{
    void *c = w->ctx;
    psimp__free(c, w->L, w->nl * 3 * sizeof(double));
    psimp__free(c, w->L0, w->nl * 3 * sizeof(double));
    psimp__free(c, w->M, w->nl * 6 * sizeof(double));
    psimp__free(c, w->D, w->nl * 3 * sizeof(double));
    psimp__free(c, w->G, w->nl * 3 * sizeof(double));
    psimp__free(c, w->step, w->nl * sizeof(double));
    psimp__free(c, w->mark, w->nl);
    psimp__free(c, w->fixed, w->nl);
    psimp__free(c, w->P, w->nv * 2 * sizeof(double));
    psimp__free(c, w->vl_first, (w->nv + 1) * sizeof(psimp_index));
    psimp__free(c, w->vl, w->vl_cap * sizeof(psimp_index));
    psimp__free(c, w->dest, w->nh * sizeof(psimp_index));
    psimp__free(c, w->hsign, w->nh);
    psimp__free(c, w->tri, w->tri_cap * 3 * sizeof(psimp_index));
    psimp__free(c, w->pair, w->pair_cap * 2 * sizeof(psimp_index));
    psimp__free(c, w->xl_first, (w->nl + 1) * sizeof(psimp_index));
    psimp__free(c, w->xl, w->xl_cap * sizeof(psimp_index));
    psimp__free(c, w->ld_first, (w->nl + 1) * sizeof(psimp_index));
    psimp__free(c, w->ld, w->ld_cap * sizeof(psimp_index));
    psimp__free(c, w->vh_first, (w->nv + 1) * sizeof(psimp_index));
    psimp__free(c, w->vh, w->vh_cap * sizeof(psimp_index));
    psimp__free(c, w->cur, w->nl * sizeof(double));
    psimp__free(c, w->mlist, w->nl * sizeof(psimp_index));
    psimp__free(c, w->clist, w->nl * sizeof(psimp_index));
    psimp__free(c, w->clist2, w->nl * sizeof(psimp_index));
    psimp__free(c, w->vlist, w->nv * sizeof(psimp_index));
    psimp__free(c, w->lstamp, w->nl * sizeof(unsigned));
    psimp__free(c, w->vstamp, w->nv * sizeof(unsigned));
    memset(w, 0, sizeof(*w));
    w->ctx = c;
}

/* Distinct values per key, sorted: keys[i] in [0, n). first has n + 1 entries. */
static psimp_result psimp__simplify_csr(void *ctx, size_t n, const psimp_index *keys, const psimp_index *vals,
                                        size_t m, psimp_index **out_first, psimp_index **out_items, size_t *out_cap)
{
    psimp_index *first, *items, *fill;
    size_t i, k;
    *out_first = NULL; *out_items = NULL; *out_cap = 0;
    first = PSIMP__CAST(psimp_index *, psimp__calloc_array(ctx, n + 1, sizeof(psimp_index)));
    items = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, m ? m : 1, sizeof(psimp_index)));
    fill = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, n + 1, sizeof(psimp_index)));
    if (!first || !items || !fill) {
        psimp__free(ctx, first, (n + 1) * sizeof(psimp_index));
        psimp__free(ctx, items, (m ? m : 1) * sizeof(psimp_index));
        psimp__free(ctx, fill, (n + 1) * sizeof(psimp_index));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < m; ++i) first[keys[i] + 1]++;
    for (k = 0; k < n; ++k) first[k + 1] += first[k];
    memcpy(fill, first, (n + 1) * sizeof(psimp_index));
    for (i = 0; i < m; ++i) items[fill[keys[i]]++] = vals[i];
    /* sort each run (short: insertion sort), then compact unique values in place */
    for (k = 0, i = 0; k < n; ++k) {
        size_t a = first[k], b = first[k + 1], x, y;
        for (x = a + 1; x < b; ++x) {
            psimp_index t = items[x];
            for (y = x; y > a && items[y - 1] > t; --y) items[y] = items[y - 1];
            items[y] = t;
        }
        first[k] = (psimp_index)i;
        for (x = a; x < b; ++x)
            if (x == a || items[x] != items[x - 1]) items[i++] = items[x];
    }
    first[n] = (psimp_index)i;
    psimp__free(ctx, fill, (n + 1) * sizeof(psimp_index));
    *out_first = first; *out_items = items; *out_cap = m ? m : 1;
    return PSIMP_OK;
}

static int psimp__simplify_cmp_tri(const void *x, const void *y, void *ctx)
{
    const psimp_index *a = (const psimp_index *)x, *b = (const psimp_index *)y;
    size_t k, n = *(const size_t *)ctx;
    for (k = 0; k < n; ++k)
        if (a[k] != b[k]) return a[k] < b[k] ? -1 : 1;
    return 0;
}

static void psimp__simplify_sort3(psimp_index *t)
{
    psimp_index x;
    if (t[0] > t[1]) { x = t[0]; t[0] = t[1]; t[1] = x; }
    if (t[1] > t[2]) { x = t[1]; t[1] = t[2]; t[2] = x; }
    if (t[0] > t[1]) { x = t[0]; t[0] = t[1]; t[1] = x; }
}

static psimp_result psimp__simplify_push(void *ctx, psimp_index **arr, size_t *count, size_t *cap, size_t width,
                                         const psimp_index *v)
{
    if (*count + 1 > *cap) {
        size_t nc = *cap ? *cap * 2 : 64, bytes;
        void *q;
        if (!psimp__size_mul(nc, width * sizeof(psimp_index), &bytes)) return PSIMP_ERR_TOO_LARGE;
        q = psimp__realloc(ctx, *arr, *cap * width * sizeof(psimp_index), bytes);
        if (!q) return PSIMP_ERR_OUT_OF_MEMORY;
        *arr = PSIMP__CAST(psimp_index *, q);
        *cap = nc;
    }
    memcpy(*arr + *count * width, v, width * sizeof(psimp_index));
    ++*count;
    return PSIMP_OK;
}

/* Sorts and deduplicates an array of `count` tuples of `width` indices. */
static psimp_result psimp__simplify_unique(void *ctx, psimp_index *arr, size_t *count, size_t width)
{
    size_t i, k = 0;
    psimp_result r = psimp__sort(ctx, arr, *count, width * sizeof(psimp_index), psimp__simplify_cmp_tri, &width);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < *count; ++i)
        if (k == 0 || psimp__simplify_cmp_tri(arr + i * width, arr + (k - 1) * width, &width) != 0)
            memmove(arr + (k++) * width, arr + i * width, width * sizeof(psimp_index));
    *count = k;
    return PSIMP_OK;
}

static psimp_index psimp__simplify_next(const psimp_partition *p, size_t h)
{
    const psimp_partition_face *f = &p->faces[p->halfedges[h].face];
    return (psimp_index)((h + 1 < (size_t)f->first + f->count) ? h + 1 : f->first);
}

/* Incidences, triplets and pairs of the current partition. */
static psimp_result psimp__simplify_terms(const psimp_partition *p, psimp__simplify_work *w)
{
    void *ctx = w->ctx;
    psimp_index *keys = NULL, *vals = NULL, t[3];
    size_t h, v, m = 2 * p->halfedge_count, a, b, mk = m > 2 * p->vertex_count ? m : 2 * p->vertex_count;
    psimp_result r = PSIMP_OK;
    keys = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, mk ? mk : 1, sizeof(psimp_index)));
    vals = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, mk ? mk : 1, sizeof(psimp_index)));
    if (!keys || !vals) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (h = 0; h < p->halfedge_count; ++h) {
        w->dest[h] = p->halfedges[psimp__simplify_next(p, h)].origin;
        keys[2 * h] = p->halfedges[h].origin; vals[2 * h] = p->halfedges[h].line;
        keys[2 * h + 1] = w->dest[h]; vals[2 * h + 1] = p->halfedges[h].line;
    }
    if ((r = psimp__simplify_csr(ctx, p->vertex_count, keys, vals, m, &w->vl_first, &w->vl, &w->vl_cap)) != PSIMP_OK)
        goto done;
    for (h = 0; h < p->halfedge_count && r == PSIMP_OK; ++h) {
        psimp_index i = p->halfedges[h].line, u = p->halfedges[h].origin, d = w->dest[h];
        if (p->halfedges[h].twin != PSIMP_NONE && p->halfedges[h].twin < h) continue;
        for (a = w->vl_first[u]; a < w->vl_first[u + 1] && r == PSIMP_OK; ++a)
            for (b = w->vl_first[d]; b < w->vl_first[d + 1]; ++b) {
                if (w->vl[a] == i || w->vl[b] == i || w->vl[a] == w->vl[b]) continue;
                t[0] = i; t[1] = w->vl[a]; t[2] = w->vl[b];
                psimp__simplify_sort3(t);
                if ((r = psimp__simplify_push(ctx, &w->tri, &w->ntri, &w->tri_cap, 3, t)) != PSIMP_OK) break;
            }
    }
    for (v = 0; v < p->vertex_count && r == PSIMP_OK; ++v) {
        psimp_index l0 = p->vertices[v].line0, l1 = p->vertices[v].line1;
        for (a = w->vl_first[v]; a < w->vl_first[v + 1] && r == PSIMP_OK; ++a) {
            if (w->vl[a] != l0 && w->vl[a] != l1) {
                t[0] = l0; t[1] = l1; t[2] = w->vl[a];
                psimp__simplify_sort3(t);
                if ((r = psimp__simplify_push(ctx, &w->tri, &w->ntri, &w->tri_cap, 3, t)) != PSIMP_OK) break;
            }
            for (b = a + 1; b < w->vl_first[v + 1]; ++b) {
                t[0] = w->vl[a]; t[1] = w->vl[b];
                if ((r = psimp__simplify_push(ctx, &w->pair, &w->npair, &w->pair_cap, 2, t)) != PSIMP_OK) break;
            }
        }
    }
    if (r == PSIMP_OK) r = psimp__simplify_unique(ctx, w->tri, &w->ntri, 3);
    if (r == PSIMP_OK) r = psimp__simplify_unique(ctx, w->pair, &w->npair, 2);
    if (r == PSIMP_OK) { /* extra incidences, line -> vertex (keys and vals reused) */
        size_t n = 0;
        for (v = 0; v < p->vertex_count; ++v)
            for (a = w->vl_first[v]; a < w->vl_first[v + 1]; ++a)
                if (w->vl[a] != p->vertices[v].line0 && w->vl[a] != p->vertices[v].line1) {
                    keys[n] = w->vl[a];
                    vals[n++] = (psimp_index)v;
                }
        r = psimp__simplify_csr(ctx, p->line_count, keys, vals, n, &w->xl_first, &w->xl, &w->xl_cap);
    }
    if (r == PSIMP_OK) { /* line -> vertices it defines */
        for (v = 0; v < p->vertex_count; ++v) {
            keys[2 * v] = p->vertices[v].line0; vals[2 * v] = (psimp_index)v;
            keys[2 * v + 1] = p->vertices[v].line1; vals[2 * v + 1] = (psimp_index)v;
        }
        r = psimp__simplify_csr(ctx, p->line_count, keys, vals, 2 * p->vertex_count, &w->ld_first, &w->ld, &w->ld_cap);
    }
    if (r == PSIMP_OK) { /* vertex -> half-edges that start or end there */
        for (h = 0; h < p->halfedge_count; ++h) {
            keys[2 * h] = p->halfedges[h].origin; vals[2 * h] = (psimp_index)h;
            keys[2 * h + 1] = w->dest[h]; vals[2 * h + 1] = (psimp_index)h;
        }
        r = psimp__simplify_csr(ctx, p->vertex_count, keys, vals, m, &w->vh_first, &w->vh, &w->vh_cap);
    }
done:
    psimp__free(ctx, keys, (mk ? mk : 1) * sizeof(psimp_index));
    psimp__free(ctx, vals, (mk ? mk : 1) * sizeof(psimp_index));
    return r;
}

/* Allocates the work arrays and fills lines, metrics, positions, terms, half-edge signs. */
static psimp_result psimp__simplify_work_init(const psimp_partition *p, const psimp__simplify_params *pr,
                                              psimp__simplify_work *w)
{
    void *ctx = p->alloc_ctx;
    size_t i, f;
    memset(w, 0, sizeof(*w));
    w->ctx = ctx;
    w->nl = p->line_count; w->nv = p->vertex_count; w->nh = p->halfedge_count;
    w->L = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, 3 * sizeof(double)));
    w->L0 = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, 3 * sizeof(double)));
    w->M = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, 6 * sizeof(double)));
    w->D = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, 3 * sizeof(double)));
    w->G = PSIMP__CAST(double *, psimp__calloc_array(ctx, w->nl, 3 * sizeof(double)));
    w->step = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, sizeof(double)));
    w->mark = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, w->nl, 1));
    w->fixed = PSIMP__CAST(unsigned char *, psimp__alloc_array(ctx, w->nl, 1));
    w->P = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nv, 2 * sizeof(double)));
    w->dest = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nh, sizeof(psimp_index)));
    w->hsign = PSIMP__CAST(signed char *, psimp__alloc_array(ctx, w->nh, 1));
    w->cur = PSIMP__CAST(double *, psimp__alloc_array(ctx, w->nl, sizeof(double)));
    w->mlist = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nl, sizeof(psimp_index)));
    w->clist = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nl, sizeof(psimp_index)));
    w->clist2 = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nl, sizeof(psimp_index)));
    w->vlist = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, w->nv, sizeof(psimp_index)));
    w->lstamp = PSIMP__CAST(unsigned *, psimp__calloc_array(ctx, w->nl, sizeof(unsigned)));
    w->vstamp = PSIMP__CAST(unsigned *, psimp__calloc_array(ctx, w->nv, sizeof(unsigned)));
    if (!w->L || !w->L0 || !w->M || !w->D || !w->G || !w->step || !w->mark || !w->fixed || !w->P || !w->dest || !w->hsign ||
        !w->cur || !w->mlist || !w->clist || !w->clist2 || !w->vlist || !w->lstamp || !w->vstamp)
        return PSIMP_ERR_OUT_OF_MEMORY;
    memset(w->mark, 0, w->nl);
    for (i = 0; i < w->nl; ++i) { w->cur[i] = 0.0; w->step[i] = 0.0; }
    for (i = 0; i < w->nl; ++i) {
        const psimp_partition_line *l = &p->lines[i];
        double n = l->segment_count > 0 ? (double)l->segment_count : 1.0;
        w->fixed[i] = (unsigned char)(l->is_boundary != 0);
        w->L[3 * i] = l->line.a; w->L[3 * i + 1] = l->line.b; w->L[3 * i + 2] = l->line.c;
        memcpy(w->M + 6 * i, l->fidelity, 6 * sizeof(double));
        w->M[6 * i] += 0.5 * n * pr->lmin2; /* eq. 3: l_min^2 / 2 per segment on the rotation part */
        w->M[6 * i + 3] += 0.5 * n * pr->lmin2;
        if (!(w->M[6 * i + 5] > 0.0)) w->M[6 * i + 5] = 1.0; /* a line without segments: unit metric */
    }
    memcpy(w->L0, w->L, w->nl * 3 * sizeof(double));
    for (i = 0; i < w->nv; ++i) { w->P[2 * i] = p->vertices[i].x; w->P[2 * i + 1] = p->vertices[i].y; }
    /* travel direction of each half-edge from the side of its face's centroid (convex faces) */
    for (f = 0; f < p->face_count; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        double cx = 0.0, cy = 0.0;
        size_t k;
        for (k = 0; k < fc->count; ++k) {
            cx += p->vertices[p->halfedges[fc->first + k].origin].x;
            cy += p->vertices[p->halfedges[fc->first + k].origin].y;
        }
        cx /= (double)fc->count; cy /= (double)fc->count;
        for (k = 0; k < fc->count; ++k) {
            const double *l = w->L + 3 * p->halfedges[fc->first + k].line;
            /* from the edge itself (valid input: positive length); on a zero-length edge, from
             * the side of the centroid: the left of direction (b, -a) is where a x + b y + c > 0 */
            size_t h = fc->first + k, hn = fc->first + (k + 1) % fc->count;
            const psimp_partition_vertex *o = &p->vertices[p->halfedges[h].origin];
            const psimp_partition_vertex *e = &p->vertices[p->halfedges[hn].origin];
            double t = (e->x - o->x) * l[1] - (e->y - o->y) * l[0];
            if (t != 0.0) w->hsign[h] = (signed char)(t > 0.0 ? 1 : -1);
            else w->hsign[h] = (signed char)(l[0] * cx + l[1] * cy + l[2] > 0.0 ? 1 : -1);
        }
    }
    return psimp__simplify_terms(p, w);
}

/* E (normalized frame) of lines L with metrics M; D (3 per line) receives dE/dL when not NULL. */
static double psimp__simplify_eval(const psimp__simplify_params *pr, const psimp__simplify_work *w,
                                   const double *L, double *D)
{
    double e_fid = 0.0, e_con = 0.0, e_ort = 0.0;
    size_t i;
    for (i = 0; i < w->nl; ++i) {
        const double *m = w->M + 6 * i, *l = L + 3 * i;
        double q0 = m[0] * l[0] + m[1] * l[1] + m[2] * l[2];
        double q1 = m[1] * l[0] + m[3] * l[1] + m[4] * l[2];
        double q2 = m[2] * l[0] + m[4] * l[1] + m[5] * l[2];
        if (w->fixed[i]) { if (D) D[3 * i] = D[3 * i + 1] = D[3 * i + 2] = 0.0; continue; } /* box lines never move */
        e_fid += 0.5 * (l[0] * q0 + l[1] * q1 + l[2] * q2);
        if (D) { D[3 * i] = q0; D[3 * i + 1] = q1; D[3 * i + 2] = q2; } /* d(1/2 L^T M L) = M L */
    }
    for (i = 0; i < w->ntri; ++i) {
        const psimp_index *t = w->tri + 3 * i;
        const double *x = L + 3 * t[0], *y = L + 3 * t[1], *z = L + 3 * t[2];
        double xy0 = x[1] * y[2] - x[2] * y[1], xy1 = x[2] * y[0] - x[0] * y[2], xy2 = x[0] * y[1] - x[1] * y[0];
        double det = xy0 * z[0] + xy1 * z[1] + xy2 * z[2], s;
        if (!(fabs(det) < pr->epsilon)) { e_con += pr->epsilon; continue; }
        e_con += fabs(det);
        if (!D || det == 0.0) continue;
        s = det > 0.0 ? pr->lambda1 : -pr->lambda1;
        D[3 * t[0]] += s * (y[1] * z[2] - y[2] * z[1]);
        D[3 * t[0] + 1] += s * (y[2] * z[0] - y[0] * z[2]);
        D[3 * t[0] + 2] += s * (y[0] * z[1] - y[1] * z[0]);
        D[3 * t[1]] += s * (z[1] * x[2] - z[2] * x[1]);
        D[3 * t[1] + 1] += s * (z[2] * x[0] - z[0] * x[2]);
        D[3 * t[1] + 2] += s * (z[0] * x[1] - z[1] * x[0]);
        D[3 * t[2]] += s * xy0;
        D[3 * t[2] + 1] += s * xy1;
        D[3 * t[2] + 2] += s * xy2;
    }
    for (i = 0; i < w->npair; ++i) {
        const double *x = L + 3 * w->pair[2 * i], *y = L + 3 * w->pair[2 * i + 1];
        double d = x[0] * y[0] + x[1] * y[1], s;
        if (!(fabs(d) < pr->sin_amax)) { e_ort += pr->sin_amax; continue; }
        e_ort += fabs(d);
        if (!D || d == 0.0) continue;
        s = d > 0.0 ? pr->lambda2 : -pr->lambda2;
        D[3 * w->pair[2 * i]] += s * y[0];
        D[3 * w->pair[2 * i] + 1] += s * y[1];
        D[3 * w->pair[2 * i + 1]] += s * x[0];
        D[3 * w->pair[2 * i + 1] + 1] += s * x[1];
    }
    return e_fid + pr->lambda1 * e_con + pr->lambda2 * e_ort;
}

PSIMP_API psimp_result psimp_simplify_energy(const psimp_partition *p, const psimp_simplify_options *opt,
                                             double *out_energy, double *out_derivative)
{
    psimp__simplify_params pr;
    psimp__simplify_work w;
    psimp_result r;
    double e;
    if (!p || (p->line_count && !p->lines)) return PSIMP_ERR_INVALID_ARGUMENT;
    if ((r = psimp__simplify_params_make(opt, p, &pr)) != PSIMP_OK) return r;
    r = psimp__simplify_work_init(p, &pr, &w);
    if (r == PSIMP_OK) {
        e = psimp__simplify_eval(&pr, &w, w.L, w.D);
        if (out_energy) *out_energy = e;
        if (out_derivative) memcpy(out_derivative, w.D, w.nl * 3 * sizeof(double));
    }
    psimp__simplify_work_free(&w);
    return r;
}

/* ---- guarded descent (eq. 12, Algorithm 1 inner loop) --------------------- */

static void psimp__simplify_mark(psimp__simplify_work *w, psimp_index l)
{
    if (w->mark[l]) return;
    w->mark[l] = 1;
    w->mlist[w->nm++] = l;
}

static void psimp__simplify_mark_vertex(const psimp_partition *p, psimp__simplify_work *w, psimp_index v)
{
    psimp__simplify_mark(w, p->vertices[v].line0);
    psimp__simplify_mark(w, p->vertices[v].line1);
}

/* Position of v from its defining lines; 0 (and lines marked) when at infinity or far out. */
static int psimp__simplify_vertex_pos(const psimp_partition *p, psimp__simplify_work *w, size_t v)
{
    const double *x = w->L + 3 * p->vertices[v].line0, *y = w->L + 3 * p->vertices[v].line1;
    double hx = x[1] * y[2] - x[2] * y[1], hy = x[2] * y[0] - x[0] * y[2], hw = x[0] * y[1] - x[1] * y[0];
    double px = hx / hw, py = hy / hw;
    if (hw == 0.0 || !psimp__isfinite(px) || !psimp__isfinite(py) || px * px + py * py > 4.0) {
        psimp__simplify_mark_vertex(p, w, (psimp_index)v);
        return 0;
    }
    w->P[2 * v] = px;
    w->P[2 * v + 1] = py;
    return 1;
}

/* Extra lines of v must pass through it (fused points stay fused). */
static size_t psimp__simplify_check_extra(const psimp_partition *p, psimp__simplify_work *w, size_t v)
{
    size_t a, bad = 0;
    for (a = w->vl_first[v]; a < w->vl_first[v + 1]; ++a) {
        psimp_index m = w->vl[a];
        const double *l = w->L + 3 * m;
        if (m == p->vertices[v].line0 || m == p->vertices[v].line1) continue;
        if (!(fabs(l[0] * w->P[2 * v] + l[1] * w->P[2 * v + 1] + l[2]) <= PSIMP__SIMPLIFY_CONCURRENT)) {
            psimp__simplify_mark(w, m);
            psimp__simplify_mark_vertex(p, w, (psimp_index)v);
            ++bad;
        }
    }
    return bad;
}

/* Half-edge h not inverted by more than d_p, and the corner at its origin turns left. */
static size_t psimp__simplify_check_edge(const psimp_partition *p, psimp__simplify_work *w, size_t h, double d_p)
{
    const psimp_partition_face *fc = &p->faces[p->halfedges[h].face];
    size_t hp = h == (size_t)fc->first ? (size_t)fc->first + fc->count - 1 : h - 1, bad = 0;
    psimp_index li = p->halfedges[h].line, lp = p->halfedges[hp].line;
    psimp_index u = p->halfedges[h].origin, d = w->dest[h];
    const double *l = w->L + 3 * li, *q = w->L + 3 * lp;
    double s = (double)w->hsign[h], sp = (double)w->hsign[hp];
    double len = s * ((w->P[2 * d] - w->P[2 * u]) * l[1] - (w->P[2 * d + 1] - w->P[2 * u + 1]) * l[0]);
    if (!(len >= -d_p)) {
        psimp__simplify_mark(w, li);
        psimp__simplify_mark_vertex(p, w, u);
        psimp__simplify_mark_vertex(p, w, d);
        ++bad;
    }
    if (li != lp) {
        /* directions (b, -a) of the incoming and outgoing edges must turn left */
        double cr = sp * s * (q[1] * (-l[0]) - (-q[0]) * l[1]);
        if (!(cr >= -1e-12)) {
            psimp__simplify_mark(w, li);
            psimp__simplify_mark(w, lp);
            psimp__simplify_mark_vertex(p, w, u);
            ++bad;
        }
    }
    return bad;
}

/* Recomputes vertex positions from their defining lines and marks the lines of every element
 * that is no longer valid: an edge inverted by more than d_p, a reflex corner, a vertex at
 * infinity, a fused point off one of its lines. Returns the number of such elements. O(n). */
static size_t psimp__simplify_guard(const psimp_partition *p, psimp__simplify_work *w, double d_p)
{
    size_t v, h, bad = 0;
    for (v = 0; v < w->nv; ++v) bad += (size_t)!psimp__simplify_vertex_pos(p, w, v);
    for (v = 0; v < w->nv; ++v) bad += psimp__simplify_check_extra(p, w, v);
    for (h = 0; h < w->nh; ++h) bad += psimp__simplify_check_edge(p, w, h, d_p);
    return bad;
}

/* The same, only around the lines lines[0 .. n): the vertices on them (defined or extra), the
 * half-edges at those vertices and their corners. Cost: the size of that neighbourhood. */
static size_t psimp__simplify_guard_local(const psimp_partition *p, psimp__simplify_work *w, double d_p,
                                          const psimp_index *lines, size_t n)
{
    size_t k, a, nvx = 0, bad = 0;
    if (++w->stamp == 0) { memset(w->vstamp, 0, w->nv * sizeof(unsigned)); w->stamp = 1; }
    for (k = 0; k < n; ++k) {
        psimp_index l = lines[k];
        for (a = w->ld_first[l]; a < w->ld_first[l + 1]; ++a)
            if (w->vstamp[w->ld[a]] != w->stamp) { w->vstamp[w->ld[a]] = w->stamp; w->vlist[nvx++] = w->ld[a]; }
        for (a = w->xl_first[l]; a < w->xl_first[l + 1]; ++a)
            if (w->vstamp[w->xl[a]] != w->stamp) { w->vstamp[w->xl[a]] = w->stamp; w->vlist[nvx++] = w->xl[a]; }
    }
    for (k = 0; k < nvx; ++k) bad += (size_t)!psimp__simplify_vertex_pos(p, w, w->vlist[k]);
    for (k = 0; k < nvx; ++k) {
        psimp_index v = w->vlist[k];
        bad += psimp__simplify_check_extra(p, w, v);
        for (a = w->vh_first[v]; a < w->vh_first[v + 1]; ++a) {
            psimp_index h = w->vh[a];
            /* each edge once: from its origin when the origin is in the list */
            if (p->halfedges[h].origin != v && w->vstamp[p->halfedges[h].origin] == w->stamp) continue;
            bad += psimp__simplify_check_edge(p, w, h, d_p);
        }
    }
    return bad;
}

static void psimp__simplify_positions(const psimp_partition *p, psimp__simplify_work *w)
{
    size_t v;
    for (v = 0; v < w->nv; ++v) {
        const double *x = w->L + 3 * p->vertices[v].line0, *y = w->L + 3 * p->vertices[v].line1;
        double hw = x[0] * y[1] - x[1] * y[0];
        double px = (x[1] * y[2] - x[2] * y[1]) / hw, py = (x[2] * y[0] - x[0] * y[2]) / hw;
        if (hw == 0.0 || !psimp__isfinite(px) || !psimp__isfinite(py)) continue;
        w->P[2 * v] = px;
        w->P[2 * v + 1] = py;
    }
}

/* Number of edges shorter than fuse_p (collapsed or slightly inverted): due for point fusion. */
static size_t psimp__simplify_collapsed(const psimp_partition *p, const psimp__simplify_work *w, double fuse_p)
{
    size_t h, n = 0;
    for (h = 0; h < w->nh; ++h) {
        psimp_index u = p->halfedges[h].origin, d = w->dest[h];
        const double *l = w->L + 3 * p->halfedges[h].line;
        double len = (double)w->hsign[h] * ((w->P[2 * d] - w->P[2 * u]) * l[1] - (w->P[2 * d + 1] - w->P[2 * u + 1]) * l[0]);
        if (len < fuse_p) ++n;
    }
    return n;
}

/* Refits line i through the vertices where it is an extra line (translated through one, the line
 * through two, the orthogonal regression line through more), keeping its orientation. */
static void psimp__simplify_refit(psimp__simplify_work *w, size_t i)
{
    size_t a, n = w->xl_first[i + 1] - w->xl_first[i];
    double *l = w->L + 3 * i, cx = 0.0, cy = 0.0, sxx = 0.0, sxy = 0.0, syy = 0.0, na, nb, nn;
    for (a = w->xl_first[i]; a < w->xl_first[i + 1]; ++a) { cx += w->P[2 * w->xl[a]]; cy += w->P[2 * w->xl[a] + 1]; }
    cx /= (double)n; cy /= (double)n;
    for (a = w->xl_first[i]; a < w->xl_first[i + 1]; ++a) {
        double dx = w->P[2 * w->xl[a]] - cx, dy = w->P[2 * w->xl[a] + 1] - cy;
        sxx += dx * dx; sxy += dx * dy; syy += dy * dy;
    }
    na = l[0]; nb = l[1];
    if (n >= 2 && sxx + syy > 1e-12) {
        /* normal = eigenvector of the smaller eigenvalue of the scatter matrix */
        double t = 0.5 * atan2(2.0 * sxy, sxx - syy);
        double ux = cos(t), uy = sin(t);     /* principal direction */
        na = -uy; nb = ux;
        if (na * l[0] + nb * l[1] < 0.0) { na = -na; nb = -nb; }
    }
    nn = sqrt(na * na + nb * nb);
    l[0] = na / nn; l[1] = nb / nn;
    l[2] = -(l[0] * cx + l[1] * cy);
}

/* Keeps fused points fused during the descent: every line that is an extra line of some vertices
 * is refitted through them. The guard then checks what is left. */
static void psimp__simplify_project(const psimp_partition *p, psimp__simplify_work *w)
{
    size_t i, it;
    for (it = 0; it < 2; ++it) {
        psimp__simplify_positions(p, w);
        for (i = 0; i < w->nl; ++i)
            if (w->xl_first[i + 1] > w->xl_first[i] && !p->lines[i].is_boundary && w->step[i] > 0.0 && w->cur[i] > 0.0)
                psimp__simplify_refit(w, i);
    }
}

/* Line i at fraction cur[i] of its step from L0. */
static void psimp__simplify_apply(psimp__simplify_work *w, size_t i)
{
    if (w->step[i] > 0.0 && w->cur[i] > 0.0) {
        psimp_line2 l = psimp_simplify_line_step(psimp__simplify_L(w->L0 + 3 * i), w->G + 3 * i, w->step[i] * w->cur[i]);
        if (l.a == 0.0 && l.b == 0.0) l = psimp__simplify_L(w->L0 + 3 * i);
        w->L[3 * i] = l.a; w->L[3 * i + 1] = l.b; w->L[3 * i + 2] = l.c;
    } else {
        memcpy(w->L + 3 * i, w->L0 + 3 * i, 3 * sizeof(double));
    }
}

/* Local projection after lines list[0 .. *n) moved: the vertices they define are recomputed and
 * the extra lines through those vertices refitted; refitted lines join the list. */
static void psimp__simplify_project_local(const psimp_partition *p, psimp__simplify_work *w, psimp_index *list,
                                          size_t *n)
{
    size_t k, a, b, n0 = *n;
    for (k = 0; k < n0; ++k) {
        psimp_index l = list[k];
        for (a = w->ld_first[l]; a < w->ld_first[l + 1]; ++a) {
            psimp_index v = w->ld[a];
            const double *x = w->L + 3 * p->vertices[v].line0, *y = w->L + 3 * p->vertices[v].line1;
            double hw = x[0] * y[1] - x[1] * y[0];
            double px = (x[1] * y[2] - x[2] * y[1]) / hw, py = (x[2] * y[0] - x[0] * y[2]) / hw;
            if (hw == 0.0 || !psimp__isfinite(px) || !psimp__isfinite(py)) continue;
            w->P[2 * v] = px; w->P[2 * v + 1] = py;
        }
    }
    for (k = 0; k < n0; ++k) /* a line through fused points stays through them */
        if (w->xl_first[list[k] + 1] > w->xl_first[list[k]] && !p->lines[list[k]].is_boundary && w->step[list[k]] > 0.0 &&
            w->cur[list[k]] > 0.0)
            psimp__simplify_refit(w, list[k]);
    for (k = 0; k < n0; ++k) {
        psimp_index l = list[k];
        for (a = w->ld_first[l]; a < w->ld_first[l + 1]; ++a) {
            psimp_index v = w->ld[a];
            for (b = w->vl_first[v]; b < w->vl_first[v + 1]; ++b) {
                psimp_index m = w->vl[b];
                if (m == p->vertices[v].line0 || m == p->vertices[v].line1) continue;
                if (p->lines[m].is_boundary || !(w->step[m] > 0.0) || !(w->cur[m] > 0.0)) continue;
                psimp__simplify_apply(w, m);
                psimp__simplify_refit(w, m);
                if (w->lstamp[m] != w->stamp) { w->lstamp[m] = w->stamp; list[(*n)++] = m; }
            }
        }
    }
}

/* One gradient step at alpha. Every line takes its whole step (one O(n) check); the lines of
 * invalid elements then halve their own step (PSIMP__SIMPLIFY_HALVINGS times, then no move),
 * each retry checking only the neighbourhood of the lines it moved. A final O(n) check decides:
 * lines of what is still invalid (and was not before the step) take no step, and if that does
 * not settle within a few passes the whole step is refused, so a descent never leaves invalid
 * spots behind (they used to make whole rounds undone). Returns the number of halvings;
 * *frozen counts the lines left with no move. */
static size_t psimp__simplify_step(const psimp_partition *p, const psimp__simplify_params *pr,
                                   psimp__simplify_work *w, double alpha, size_t *frozen)
{
    size_t i, k, halvings = 0, n2;
    int pass;
    psimp__simplify_eval(pr, w, w->L, w->D);
    memcpy(w->L0, w->L, w->nl * 3 * sizeof(double));
    for (i = 0; i < w->nl; ++i) {
        const double *m = w->M + 6 * i, *g = w->G + 3 * i;
        double rot, mov, x, y, s = alpha;
        w->step[i] = 0.0;
        w->cur[i] = 0.0;
        if (p->lines[i].is_boundary) continue;
        psimp_simplify_line_gradient(psimp__simplify_L(w->L0 + 3 * i), w->M + 6 * i, w->D + 3 * i, w->G + 3 * i);
        /* trust region: a step turns a line by at most max_turn and moves the centre of its
         * segments by at most max_move, so large early steps cannot throw lines across the scene */
        x = m[2] / m[5]; y = m[4] / m[5];
        rot = alpha * sqrt(g[0] * g[0] + g[1] * g[1]);
        mov = alpha * fabs(g[0] * x + g[1] * y + g[2]);
        if (rot > pr->max_turn) s *= pr->max_turn / rot;
        if (s / alpha * mov > pr->max_move) s *= pr->max_move / (s / alpha * mov);
        w->step[i] = s;
        w->cur[i] = s > 0.0 ? 1.0 : 0.0;
        psimp__simplify_apply(w, i);
    }
    psimp__simplify_project(p, w);
    w->nm = 0;
    psimp__simplify_guard(p, w, pr->fuse_p);
    *frozen = 0;
    for (pass = 1; pass < 64 && w->nm > 0; ++pass) {
        if (++w->stamp == 0) { memset(w->lstamp, 0, w->nl * sizeof(unsigned)); w->stamp = 1; }
        n2 = 0;
        for (k = 0; k < w->nm; ++k) {
            i = w->mlist[k];
            w->mark[i] = 0;
            if (!(w->cur[i] > 0.0)) continue;
            /* halve this line's step; after a few tries, stop it */
            w->cur[i] = (pass >= PSIMP__SIMPLIFY_HALVINGS || w->cur[i] < 1.0 / 1048576.0) ? 0.0 : 0.5 * w->cur[i];
            if (w->cur[i] == 0.0) ++*frozen;
            ++halvings;
            w->lstamp[i] = w->stamp; w->clist2[n2++] = (psimp_index)i;
        }
        w->nm = 0;
        if (n2 == 0) break;
        for (k = 0; k < n2; ++k) psimp__simplify_apply(w, w->clist2[k]);
        psimp__simplify_project_local(p, w, w->clist2, &n2);
        psimp__simplify_guard_local(p, w, pr->fuse_p, w->clist2, n2);
    }
    /* the local retries can leave something invalid (coupled lines): one global check decides */
    for (k = 0; k < w->nm; ++k) w->mark[w->mlist[k]] = 0;
    w->nm = 0;
    for (pass = 0; pass <= 6; ++pass) {
        size_t moved = 0;
        w->nm = 0;
        psimp__simplify_project(p, w);
        psimp__simplify_guard(p, w, pr->fuse_p);
        for (k = 0; k < w->nm; ++k) {
            i = w->mlist[k];
            w->mark[i] = 0;
            if (!(w->cur[i] > 0.0)) continue; /* bad before the step: stays */
            if (pass == 6) { moved = w->nl; break; }
            w->cur[i] = 0.0;
            psimp__simplify_apply(w, i);
            ++moved;
            ++*frozen;
        }
        for (; k < w->nm; ++k) w->mark[w->mlist[k]] = 0;
        w->nm = 0;
        if (moved == 0) break;
        if (moved == w->nl) {
            for (i = 0; i < w->nl; ++i) w->cur[i] = 0.0;
            memcpy(w->L, w->L0, w->nl * 3 * sizeof(double));
            break;
        }
    }
    psimp__simplify_positions(p, w); /* P matches L whichever way the loop ended */
    return halvings;
}

/* The inner loop of Algorithm 1: alpha_k = alpha0 r^k while alpha > alpha_min, from *alpha.
 * It also ends early (returns 1, *alpha kept) when edges have collapsed and block lines: their
 * point fusions are due before the descent can go on (the reductions are interlaced). */
static int psimp__simplify_descend(const psimp_partition *p, const psimp__simplify_params *pr,
                                   psimp__simplify_work *w, double *alpha, int may_stop, psimp_simplify_stats *st)
{
    size_t frozen;
    int steps = 0;
    for (; *alpha > pr->alpha_min; *alpha *= pr->r) {
        st->rejected_lines += psimp__simplify_step(p, pr, w, *alpha, &frozen);
        st->gradient_steps++;
        /* at least 16 steps per round, so that large scenes, where some edge is always
         * collapsing, still make their way down the schedule */
        if (may_stop && ++steps >= PSIMP__SIMPLIFY_MIN_STEPS && frozen > 0 && psimp__simplify_collapsed(p, w, pr->fuse_p) > 0) {
            *alpha *= pr->r;
            return 1;
        }
    }
    return 0;
}

/* ---- reductions: union-find decisions and their propagation (6.4) --------- */

typedef struct psimp__simplify_merge {
    void *ctx;
    size_t nl, nv;
    psimp_index *lpar, *vpar;   /* union-find parents over lines and vertices */
    double *Lrep;               /* coordinates of each root line */
    double *lw;                 /* weight (m22) of each root line */
    unsigned char *lb;          /* root line contains a box line */
    psimp_index *vl_first, *vl; /* root vertex -> root lines (last propagation pass) */
    size_t vl_cap;
    double *Q;                  /* position of each root vertex */
    unsigned char *qok;         /* root vertex has two lines or more */
    unsigned char *lockv, *lockl; /* elements that first decisions leave alone (caller's arrays) */
    int forced;                   /* propagation: merges required by the invariants ignore locks */
    size_t line_merges, point_merges, removals;
} psimp__simplify_merge;

static void psimp__simplify_merge_free(psimp__simplify_merge *g)
{
    void *c = g->ctx;
    psimp__free(c, g->lpar, g->nl * sizeof(psimp_index));
    psimp__free(c, g->vpar, g->nv * sizeof(psimp_index));
    psimp__free(c, g->Lrep, g->nl * 3 * sizeof(double));
    psimp__free(c, g->lw, g->nl * sizeof(double));
    psimp__free(c, g->lb, g->nl);
    psimp__free(c, g->vl_first, (g->nv + 1) * sizeof(psimp_index));
    psimp__free(c, g->vl, g->vl_cap * sizeof(psimp_index));
    psimp__free(c, g->Q, g->nv * 2 * sizeof(double));
    psimp__free(c, g->qok, g->nv);
    memset(g, 0, sizeof(*g));
    g->ctx = c;
}

static psimp_index psimp__simplify_find(psimp_index *par, psimp_index x)
{
    while (par[x] != x) {
        par[x] = par[par[x]];
        x = par[x];
    }
    return x;
}

static int psimp__simplify_unite_lines(psimp__simplify_merge *g, psimp_index a, psimp_index b)
{
    psimp_index ra = psimp__simplify_find(g->lpar, a), rb = psimp__simplify_find(g->lpar, b), root, other, keep;
    if (ra == rb || (g->lb[ra] && g->lb[rb]) || (!g->forced && (g->lockl[ra] || g->lockl[rb]))) return 0;
    root = ra < rb ? ra : rb;
    other = ra < rb ? rb : ra;
    /* the merged line keeps the box line, else the heavier line, else the lower index */
    if (g->lb[ra] != g->lb[rb]) keep = g->lb[ra] ? ra : rb;
    else if (g->lw[ra] != g->lw[rb]) keep = g->lw[ra] > g->lw[rb] ? ra : rb;
    else keep = root;
    memmove(g->Lrep + 3 * root, g->Lrep + 3 * keep, 3 * sizeof(double));
    g->lw[root] = g->lw[ra] + g->lw[rb];
    g->lb[root] = (unsigned char)(g->lb[ra] | g->lb[rb]);
    g->lpar[other] = root;
    g->line_merges++;
    return 1;
}

static int psimp__simplify_unite_vertices(psimp__simplify_merge *g, psimp_index a, psimp_index b)
{
    psimp_index ra = psimp__simplify_find(g->vpar, a), rb = psimp__simplify_find(g->vpar, b);
    if (ra == rb || (!g->forced && (g->lockv[ra] || g->lockv[rb]))) return 0;
    if (ra < rb) g->vpar[rb] = ra;
    else g->vpar[ra] = rb;
    g->point_merges++;
    return 1;
}

static psimp_result psimp__simplify_merge_init(const psimp_partition *p, const psimp__simplify_work *w,
                                               psimp__simplify_merge *g)
{
    size_t i;
    memset(g, 0, sizeof(*g));
    g->ctx = p->alloc_ctx;
    g->nl = p->line_count; g->nv = p->vertex_count;
    g->lpar = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->nl, sizeof(psimp_index)));
    g->vpar = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->nv, sizeof(psimp_index)));
    g->Lrep = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, g->nl, 3 * sizeof(double)));
    g->lw = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, g->nl, sizeof(double)));
    g->lb = PSIMP__CAST(unsigned char *, psimp__alloc_array(g->ctx, g->nl, 1));
    g->Q = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, g->nv, 2 * sizeof(double)));
    g->qok = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, g->nv, 1));
    if (!g->lpar || !g->vpar || !g->Lrep || !g->lw || !g->lb || !g->Q || !g->qok) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < g->nl; ++i) {
        g->lpar[i] = (psimp_index)i;
        g->lw[i] = w->M[6 * i + 5];
        g->lb[i] = (unsigned char)(p->lines[i].is_boundary != 0);
    }
    memcpy(g->Lrep, w->L, g->nl * 3 * sizeof(double));
    for (i = 0; i < g->nv; ++i) g->vpar[i] = (psimp_index)i;
    memcpy(g->Q, w->P, g->nv * 2 * sizeof(double));
    return PSIMP_OK;
}

/* First decisions of a round: the eta triplets of appendix A, and their conditions tested
 * directly on edges (shorter than d_p) and on lines meeting at a vertex (within d_l). */
static void psimp__simplify_decide(const psimp_partition *p, const psimp__simplify_work *w,
                                   const psimp__simplify_params *pr, double strict, psimp__simplify_merge *g)
{
    size_t h, a, b, v;
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_index i = p->halfedges[h].line, u = p->halfedges[h].origin, d = w->dest[h];
        const double *li = w->L + 3 * i;
        double len = (double)w->hsign[h] *
                     ((w->P[2 * d] - w->P[2 * u]) * li[1] - (w->P[2 * d + 1] - w->P[2 * u + 1]) * li[0]);
        if (p->halfedges[h].twin != PSIMP_NONE && p->halfedges[h].twin < h) continue;
        /* a collapsed (or slightly inverted) edge must go, locked or not: it is invalid as is */
        g->forced = 1;
        if (fabs(len) < pr->fuse_p) psimp__simplify_unite_vertices(g, u, d);
        g->forced = 0;
        for (a = w->vl_first[u]; a < w->vl_first[u + 1]; ++a)
            for (b = w->vl_first[d]; b < w->vl_first[d + 1]; ++b) {
                psimp_index j = w->vl[a], k = w->vl[b];
                psimp_line2 Li, Lj, Lk;
                int c;
                if (j == i || k == i || j == k) continue;
                Li = psimp__simplify_L(li); Lj = psimp__simplify_L(w->L + 3 * j); Lk = psimp__simplify_L(w->L + 3 * k);
                if (!(fabs(psimp_line2_det(Li, Lj, Lk)) < pr->eta)) continue;
                c = psimp_simplify_classify(Li, Lj, Lk, pr->fuse_p, pr->fuse_l, pr->radius);
                if (c == PSIMP_REDUCE_LINES_IJ) psimp__simplify_unite_lines(g, i, j);
                else if (c == PSIMP_REDUCE_LINES_IK) psimp__simplify_unite_lines(g, i, k);
                else if (c == PSIMP_REDUCE_LINES_JK) psimp__simplify_unite_lines(g, j, k);
                else if (c == PSIMP_REDUCE_POINTS && fabs(len) < pr->fuse_p) psimp__simplify_unite_vertices(g, u, d);
                else if (c == PSIMP_REDUCE_OUTSIDE) g->removals++;
            }
    }
    for (v = 0; v < p->vertex_count; ++v)
        for (a = w->vl_first[v]; a < w->vl_first[v + 1]; ++a)
            for (b = a + 1; b < w->vl_first[v + 1]; ++b)
                if (psimp__simplify_line_dist(w->L + 3 * w->vl[a], w->L + 3 * w->vl[b]) < strict * pr->fuse_l)
                    psimp__simplify_unite_lines(g, w->vl[a], w->vl[b]);
}

typedef struct psimp__simplify_key { psimp_index a, b, v, pad; double t; } psimp__simplify_key;

static int psimp__simplify_cmp_key(const void *x, const void *y, void *ctx)
{
    const psimp__simplify_key *p = (const psimp__simplify_key *)x, *q = (const psimp__simplify_key *)y;
    (void)ctx;
    if (p->a != q->a) return p->a < q->a ? -1 : 1;
    if (p->b != q->b) return p->b < q->b ? -1 : 1;
    if (p->t != q->t) return p->t < q->t ? -1 : 1;
    if (p->v != q->v) return p->v < q->v ? -1 : 1;
    return 0;
}

/* Root vertex -> root lines over the edges that did not collapse, and root positions from the
 * most transverse pair of their lines. */
static psimp_result psimp__simplify_incidence(const psimp_partition *p, const psimp__simplify_work *w,
                                              psimp__simplify_merge *g)
{
    size_t h, m = 0, v;
    psimp_index *keys, *vals;
    psimp_result r;
    keys = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, 2 * p->halfedge_count + 1, sizeof(psimp_index)));
    vals = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, 2 * p->halfedge_count + 1, sizeof(psimp_index)));
    if (!keys || !vals) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_index u = psimp__simplify_find(g->vpar, p->halfedges[h].origin);
        psimp_index d = psimp__simplify_find(g->vpar, w->dest[h]);
        psimp_index l = psimp__simplify_find(g->lpar, p->halfedges[h].line);
        if (u == d) continue;
        keys[m] = u; vals[m++] = l;
        keys[m] = d; vals[m++] = l;
    }
    psimp__free(g->ctx, g->vl_first, (g->nv + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, g->vl, g->vl_cap * sizeof(psimp_index));
    g->vl_first = NULL; g->vl = NULL; g->vl_cap = 0;
    if ((r = psimp__simplify_csr(g->ctx, g->nv, keys, vals, m, &g->vl_first, &g->vl, &g->vl_cap)) != PSIMP_OK) goto done;
    for (v = 0; v < g->nv; ++v) {
        size_t a, b, n = g->vl_first[v + 1] - g->vl_first[v];
        double best = -1.0;
        g->qok[v] = 0;
        if (g->vpar[v] != v || n < 2) continue;
        for (a = g->vl_first[v]; a < g->vl_first[v + 1]; ++a)
            for (b = a + 1; b < g->vl_first[v + 1]; ++b) {
                psimp_point2 q = psimp_line2_meet(psimp__simplify_L(g->Lrep + 3 * g->vl[a]),
                                                  psimp__simplify_L(g->Lrep + 3 * g->vl[b]));
                if (fabs(q.w) > best && q.w != 0.0) {
                    best = fabs(q.w);
                    g->Q[2 * v] = q.x / q.w;
                    g->Q[2 * v + 1] = q.y / q.w;
                }
            }
        g->qok[v] = (unsigned char)(best > 0.0 && psimp__isfinite(g->Q[2 * v]) && psimp__isfinite(g->Q[2 * v + 1]));
    }
    r = PSIMP_OK;
done:
    psimp__free(g->ctx, keys, (2 * p->halfedge_count + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, vals, (2 * p->halfedge_count + 1) * sizeof(psimp_index));
    return r;
}

/* Parameter of point (x, y) along the direction (b, -a) of line l. */
static double psimp__simplify_param(const double *l, const double *q) { return q[0] * l[1] - q[1] * l[0]; }

/* One propagation pass (the stack of 6.4, processed in passes): lines within d_l at a vertex
 * fuse; two lines sharing two vertices fuse those points or the lines; two vertices of a line
 * closer than d_p fuse. *changed tells whether anything merged. */
static psimp_result psimp__simplify_propagate(const psimp_partition *p, const psimp__simplify_work *w,
                                              const psimp__simplify_params *pr, psimp__simplify_merge *g, int *changed)
{
    psimp__simplify_key *keys = NULL;
    size_t nk = 0, cap = 0, v, a, b, i;
    psimp_result r;
    *changed = 0;
    if ((r = psimp__simplify_incidence(p, w, g)) != PSIMP_OK) return r;
    g->forced = 0; /* lines meeting within d_l and points closer than fuse_p: decisions */
    for (v = 0; v < g->nv; ++v)
        for (a = g->vl_first[v]; a < g->vl_first[v + 1]; ++a)
            for (b = a + 1; b < g->vl_first[v + 1]; ++b)
                if (psimp__simplify_line_dist(g->Lrep + 3 * g->vl[a], g->Lrep + 3 * g->vl[b]) < pr->fuse_l)
                    *changed |= psimp__simplify_unite_lines(g, g->vl[a], g->vl[b]);
    if (*changed) return PSIMP_OK;
    /* pairs of lines at two vertices, and vertices along each line */
    for (v = 0; v < g->nv && r == PSIMP_OK; ++v) {
        if (!g->qok[v]) continue;
        for (a = g->vl_first[v]; a < g->vl_first[v + 1] && r == PSIMP_OK; ++a) {
            for (b = a; b < g->vl_first[v + 1]; ++b) {
                psimp__simplify_key k;
                if ((r = PSIMP__GROW(g->ctx, keys, cap, nk + 1)) != PSIMP_OK) break;
                k.a = g->vl[a]; k.b = b == a ? PSIMP_NONE : g->vl[b]; k.v = (psimp_index)v; k.pad = 0;
                k.t = b == a ? psimp__simplify_param(g->Lrep + 3 * k.a, g->Q + 2 * v) : 0.0;
                keys[nk++] = k;
            }
        }
    }
    if (r == PSIMP_OK) r = psimp__sort(g->ctx, keys, nk, sizeof(*keys), psimp__simplify_cmp_key, NULL);
    for (i = 1; i < nk && r == PSIMP_OK; ++i) {
        const psimp__simplify_key *x = &keys[i - 1], *y = &keys[i];
        if (x->a != y->a || x->b != y->b || x->v == y->v) continue;
        if (x->b == PSIMP_NONE) {
            g->forced = 0;
            if (y->t - x->t < pr->fuse_p) *changed |= psimp__simplify_unite_vertices(g, x->v, y->v);
        } else {
            double dx = g->Q[2 * x->v] - g->Q[2 * y->v], dy = g->Q[2 * x->v + 1] - g->Q[2 * y->v + 1];
            double dp = sqrt(dx * dx + dy * dy) / pr->d_p;
            double dl = psimp__simplify_line_dist(g->Lrep + 3 * x->a, g->Lrep + 3 * x->b) / pr->d_l;
            g->forced = 1; /* two lines sharing two vertices: a merge is required */
            /* both vertices lie on both lines: whichever pair is closer, relative to its
             * tolerance, is one (a short sliver collapsed at both ends joins its two lines) */
            if (dp <= dl) {
                *changed |= psimp__simplify_unite_vertices(g, x->v, y->v);
            } else {
                *changed |= psimp__simplify_unite_lines(g, x->a, x->b);
            }
        }
    }
    psimp__free(g->ctx, keys, cap * sizeof(*keys));
    return r;
}

/* ---- rebuild of the partition after the merges ---------------------------- */

typedef struct psimp__simplify_cycles {
    void *ctx;
    psimp_index *cv, *cl;   /* entries: vertex (root), line (root) of the edge leaving it */
    size_t n, cap;
    psimp_index *fo;        /* face offsets, nf + 1 */
    size_t nf, fo_cap;
} psimp__simplify_cycles;

static void psimp__simplify_cycles_free(psimp__simplify_cycles *c)
{
    psimp__free(c->ctx, c->cv, c->cap * sizeof(psimp_index));
    psimp__free(c->ctx, c->cl, c->cap * sizeof(psimp_index));
    psimp__free(c->ctx, c->fo, c->fo_cap * sizeof(psimp_index));
    c->cv = c->cl = c->fo = NULL;
    c->n = c->cap = c->nf = c->fo_cap = 0;
}

static psimp_result psimp__simplify_cycles_push(psimp__simplify_cycles *c, psimp_index v, psimp_index l)
{
    if (c->n + 1 > c->cap) {
        size_t nc = c->cap ? 2 * c->cap : 256;
        psimp_index *a = PSIMP__CAST(psimp_index *, psimp__realloc(c->ctx, c->cv, c->cap * sizeof(psimp_index), nc * sizeof(psimp_index)));
        if (!a) return PSIMP_ERR_OUT_OF_MEMORY;
        c->cv = a;
        a = PSIMP__CAST(psimp_index *, psimp__realloc(c->ctx, c->cl, c->cap * sizeof(psimp_index), nc * sizeof(psimp_index)));
        if (!a) return PSIMP_ERR_OUT_OF_MEMORY; /* cv already grown: cap stays, both freed at cap */
        c->cl = a;
        c->cap = nc;
    }
    c->cv[c->n] = v;
    c->cl[c->n++] = l;
    return PSIMP_OK;
}

static psimp_result psimp__simplify_cycles_close(psimp__simplify_cycles *c)
{
    psimp_result r = PSIMP__GROW(c->ctx, c->fo, c->fo_cap, c->nf + 2);
    if (r != PSIMP_OK) return r;
    if (c->nf == 0) c->fo[0] = 0;
    c->fo[++c->nf] = (psimp_index)c->n;
    return PSIMP_OK;
}

static void psimp__simplify_remove_at(psimp_index *tv, psimp_index *tl, size_t *n, size_t at)
{
    memmove(tv + at, tv + at + 1, (*n - at - 1) * sizeof(*tv));
    memmove(tl + at, tl + at + 1, (*n - at - 1) * sizeof(*tl));
    --*n;
}

/* Removes collapsed edges, dead vertices and spikes from one mapped face cycle (in place).
 * Entry k is the edge from tv[k] to tv[k + 1] on line tl[k]. Returns the new length. */
static size_t psimp__simplify_clean_cycle(psimp_index *tv, psimp_index *tl, size_t n, const unsigned char *alive)
{
    int again = 1;
    while (again && n >= 2) {
        size_t k;
        again = 0;
        for (k = 0; k < n && n >= 2; ++k) {
            size_t k1 = (k + 1) % n, k2 = (k + 2) % n;
            if (tv[k] == tv[k1] || !alive[tv[k]]) {
                psimp__simplify_remove_at(tv, tl, &n, k); /* collapsed edge, or a vertex left with one line */
            } else if (n >= 3 && tv[k] == tv[k2]) {       /* spike v -> w -> v: drop both edges */
                psimp__simplify_remove_at(tv, tl, &n, k1 > k ? k1 : k);
                psimp__simplify_remove_at(tv, tl, &n, k1 > k ? k : k1);
            } else {
                continue;
            }
            again = 1;
            break;
        }
    }
    return n;
}

/* Maps every face through the unions, cleans it and keeps it if it still bounds an area. */
static psimp_result psimp__simplify_map_faces(const psimp_partition *p, psimp__simplify_merge *g,
                                              psimp__simplify_cycles *c)
{
    size_t f, maxc = 0, k;
    psimp_index *tv, *tl;
    psimp_result r = PSIMP_OK;
    for (f = 0; f < p->face_count; ++f) if (p->faces[f].count > maxc) maxc = p->faces[f].count;
    tv = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, maxc + 1, sizeof(psimp_index)));
    tl = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, maxc + 1, sizeof(psimp_index)));
    if (!tv || !tl) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (f = 0; f < p->face_count && r == PSIMP_OK; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        size_t n = fc->count, a, b, lines = 0;
        double area = 0.0;
        for (k = 0; k < n; ++k) {
            tv[k] = psimp__simplify_find(g->vpar, p->halfedges[fc->first + k].origin);
            tl[k] = psimp__simplify_find(g->lpar, p->halfedges[fc->first + k].line);
        }
        n = psimp__simplify_clean_cycle(tv, tl, n, g->qok);
        if (n < 3) continue;
        for (a = 0; a < n && lines < 3; ++a) {
            for (b = 0; b < a && tl[b] != tl[a]; ++b) {}
            if (b == a) ++lines;
        }
        for (k = 0; k < n; ++k) {
            const double *x = g->Q + 2 * tv[k], *y = g->Q + 2 * tv[(k + 1) % n];
            area += x[0] * y[1] - y[0] * x[1];
        }
        if (lines < 3 || !(area > 0.0)) continue;
        for (k = 0; k < n && r == PSIMP_OK; ++k) r = psimp__simplify_cycles_push(c, tv[k], tl[k]);
        if (r == PSIMP_OK) r = psimp__simplify_cycles_close(c);
    }
done:
    psimp__free(g->ctx, tv, (maxc + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, tl, (maxc + 1) * sizeof(psimp_index));
    return r;
}

/* Finds (t, v) in keys[lo, hi) sorted by psimp__simplify_cmp_key; returns hi when absent. */
static size_t psimp__simplify_bsearch(const psimp__simplify_key *keys, size_t lo, size_t hi, const psimp__simplify_key *k)
{
    size_t end = hi;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        int c = psimp__simplify_cmp_key(&keys[mid], k, NULL);
        if (c == 0) return mid;
        if (c < 0) lo = mid + 1;
        else hi = mid;
    }
    return end;
}

/* Splits every edge at the vertices of its line lying strictly between its ends (after fusions
 * the two sides of a merged line carry the vertices of both). */
static psimp_result psimp__simplify_split(psimp__simplify_merge *g, const psimp__simplify_cycles *in,
                                          psimp__simplify_cycles *out)
{
    psimp__simplify_key *keys = NULL;
    psimp_index *lfirst = NULL;
    size_t nk = 0, cap = 0, f, k, i;
    psimp_result r = PSIMP_OK;
    /* the vertices of each line that the surviving faces use, sorted along the line */
    for (f = 0; f < in->nf && r == PSIMP_OK; ++f) {
        size_t s = in->fo[f], n = in->fo[f + 1] - s;
        for (k = 0; k < 2 * n; ++k) {
            psimp__simplify_key kk;
            if ((r = PSIMP__GROW(g->ctx, keys, cap, nk + 1)) != PSIMP_OK) break;
            kk.a = in->cl[s + k / 2]; kk.b = PSIMP_NONE; kk.pad = 0;
            kk.v = in->cv[s + (k / 2 + (k & 1)) % n];
            kk.t = psimp__simplify_param(g->Lrep + 3 * kk.a, g->Q + 2 * kk.v);
            keys[nk++] = kk;
        }
    }
    if (r == PSIMP_OK) r = psimp__sort(g->ctx, keys, nk, sizeof(*keys), psimp__simplify_cmp_key, NULL);
    if (r != PSIMP_OK) goto done;
    for (i = 0, k = 0; i < nk; ++i)
        if (k == 0 || psimp__simplify_cmp_key(&keys[i], &keys[k - 1], NULL) != 0) keys[k++] = keys[i];
    nk = k;
    lfirst = PSIMP__CAST(psimp_index *, psimp__calloc_array(g->ctx, g->nl + 1, sizeof(psimp_index)));
    if (!lfirst) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < nk; ++i) lfirst[keys[i].a + 1]++;
    for (i = 0; i < g->nl; ++i) lfirst[i + 1] += lfirst[i];
    for (f = 0; f < in->nf && r == PSIMP_OK; ++f) {
        size_t s = in->fo[f], n = in->fo[f + 1] - s;
        for (k = 0; k < n && r == PSIMP_OK; ++k) {
            psimp_index u = in->cv[s + k], d = in->cv[s + (k + 1) % n], l = in->cl[s + k];
            psimp__simplify_key ku, kd;
            size_t iu, id, lo = lfirst[l], hi = lfirst[l + 1];
            if ((r = psimp__simplify_cycles_push(out, u, l)) != PSIMP_OK) break;
            ku.a = kd.a = l; ku.b = kd.b = PSIMP_NONE; ku.pad = kd.pad = 0;
            ku.v = u; ku.t = psimp__simplify_param(g->Lrep + 3 * l, g->Q + 2 * u);
            kd.v = d; kd.t = psimp__simplify_param(g->Lrep + 3 * l, g->Q + 2 * d);
            iu = psimp__simplify_bsearch(keys, lo, hi, &ku);
            id = psimp__simplify_bsearch(keys, lo, hi, &kd);
            if (iu == hi || id == hi) continue;
            if (iu < id) for (i = iu + 1; i < id && r == PSIMP_OK; ++i) r = psimp__simplify_cycles_push(out, keys[i].v, l);
            else for (i = iu; i > id + 1 && r == PSIMP_OK; --i) r = psimp__simplify_cycles_push(out, keys[i - 1].v, l);
        }
        if (r == PSIMP_OK) r = psimp__simplify_cycles_close(out);
    }
done:
    psimp__free(g->ctx, keys, cap * sizeof(*keys));
    psimp__free(g->ctx, lfirst, (g->nl + 1) * sizeof(psimp_index));
    return r;
}

static int psimp__simplify_cmp_u64(const void *x, const void *y, void *ctx)
{
    uint64_t a = *(const uint64_t *)x, b = *(const uint64_t *)y;
    (void)ctx;
    return (a > b) - (a < b);
}

static void psimp__simplify_partition_release(psimp_partition *q)
{
    /* frees what a rebuild allocated; segments belong to the source partition */
    void *c = q->alloc_ctx;
    psimp__free(c, q->lines, q->line_count * sizeof(*q->lines));
    psimp__free(c, q->vertices, q->vertex_count * sizeof(*q->vertices));
    psimp__free(c, q->halfedges, q->halfedge_count * sizeof(*q->halfedges));
    psimp__free(c, q->faces, q->face_count * sizeof(*q->faces));
    psimp__free(c, q->line_segments, q->line_segment_count * sizeof(*q->line_segments));
    q->lines = NULL; q->vertices = NULL; q->halfedges = NULL; q->faces = NULL; q->line_segments = NULL;
}

/* Lines of the rebuilt partition: root coordinates, summed fidelity (M_f = M_i + M_j), the union
 * of the segments in the order of the old lines. newl maps old roots to new indices. */
static psimp_result psimp__simplify_build_lines(const psimp_partition *p, psimp__simplify_merge *g,
                                                const psimp_index *newl, size_t nl, psimp_partition *q)
{
    size_t i, k, total = 0;
    psimp_index *fill;
    q->lines = PSIMP__CAST(psimp_partition_line *, psimp__calloc_array(q->alloc_ctx, nl, sizeof(*q->lines)));
    fill = PSIMP__CAST(psimp_index *, psimp__calloc_array(q->alloc_ctx, nl + 1, sizeof(psimp_index)));
    if (!q->lines || !fill) {
        psimp__free(q->alloc_ctx, fill, (nl + 1) * sizeof(psimp_index));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    q->line_count = nl;
    for (i = 0; i < p->line_count; ++i) {
        psimp_index r = psimp__simplify_find(g->lpar, (psimp_index)i), n = newl[r];
        psimp_partition_line *d = &q->lines[n == PSIMP_NONE ? 0 : n];
        if (n == PSIMP_NONE) continue;
        d->line = psimp__simplify_L(g->Lrep + 3 * r);
        for (k = 0; k < 6; ++k) d->fidelity[k] += p->lines[i].fidelity[k];
        d->segment_count += p->lines[i].segment_count;
        d->is_boundary |= p->lines[i].is_boundary;
        total += p->lines[i].segment_count;
    }
    for (i = 0; i < nl; ++i) fill[i + 1] = fill[i] + q->lines[i].segment_count;
    for (i = 0; i < nl; ++i) q->lines[i].segment_first = fill[i];
    q->line_segments = PSIMP__CAST(psimp_index *, psimp__alloc_array(q->alloc_ctx, total, sizeof(psimp_index)));
    if (total && !q->line_segments) {
        psimp__free(q->alloc_ctx, fill, (nl + 1) * sizeof(psimp_index));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    q->line_segment_count = total;
    for (i = 0; i < p->line_count; ++i) {
        psimp_index n = newl[psimp__simplify_find(g->lpar, (psimp_index)i)];
        if (n == PSIMP_NONE) continue;
        for (k = 0; k < p->lines[i].segment_count; ++k)
            q->line_segments[fill[n]++] = p->line_segments[p->lines[i].segment_first + k];
    }
    psimp__free(q->alloc_ctx, fill, (nl + 1) * sizeof(psimp_index));
    return PSIMP_OK;
}

/* Vertices (most transverse pair of their lines), faces, half-edges and twins from the cycles. */
static psimp_result psimp__simplify_build_topology(const psimp__simplify_cycles *c, const psimp_index *newv,
                                                   const psimp_index *newl, size_t nv, psimp_partition *q,
                                                   unsigned char *badv)
{
    void *ctx = q->alloc_ctx;
    psimp_index *keys = NULL, *vals = NULL, *first = NULL, *items = NULL;
    unsigned char *thru = NULL;
    uint64_t *ends = NULL;
    size_t items_cap = 0, f, k, h, v, nh = c->n;
    psimp_result r = PSIMP_OK;
    q->vertices = PSIMP__CAST(psimp_partition_vertex *, psimp__alloc_array(ctx, nv, sizeof(*q->vertices)));
    q->faces = PSIMP__CAST(psimp_partition_face *, psimp__alloc_array(ctx, c->nf, sizeof(*q->faces)));
    q->halfedges = PSIMP__CAST(psimp_partition_halfedge *, psimp__alloc_array(ctx, nh, sizeof(*q->halfedges)));
    keys = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, 2 * nh, sizeof(psimp_index)));
    vals = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, 2 * nh, sizeof(psimp_index)));
    ends = PSIMP__CAST(uint64_t *, psimp__alloc_array(ctx, nh, 2 * sizeof(uint64_t)));
    if (!q->vertices || !q->faces || !q->halfedges || !keys || !vals || !ends) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    q->vertex_count = nv; q->face_count = c->nf; q->halfedge_count = nh;
    for (f = 0; f < c->nf; ++f) {
        size_t s = c->fo[f], n = c->fo[f + 1] - s;
        q->faces[f].first = (psimp_index)s;
        q->faces[f].count = (psimp_index)n;
        for (k = 0; k < n; ++k) {
            psimp_partition_halfedge *e = &q->halfedges[s + k];
            e->origin = newv[c->cv[s + k]];
            e->line = newl[c->cl[s + k]];
            e->face = (psimp_index)f;
            e->twin = PSIMP_NONE;
            keys[2 * (s + k)] = e->origin; vals[2 * (s + k)] = e->line;
            keys[2 * (s + k) + 1] = newv[c->cv[s + (k + 1) % n]]; vals[2 * (s + k) + 1] = e->line;
            ends[2 * (s + k)] = ((uint64_t)e->origin << 32) | keys[2 * (s + k) + 1];
            ends[2 * (s + k) + 1] = s + k;
        }
    }
    if ((r = psimp__simplify_csr(ctx, nv, keys, vals, 2 * nh, &first, &items, &items_cap)) != PSIMP_OK) goto done;
    /* lines that run straight through a vertex (flat corner) or are box lines are preferred in
     * its defining pair: a flat corner on a line off the vertex would be a reflex corner */
    thru = PSIMP__CAST(unsigned char *, psimp__calloc_array(ctx, items_cap, 1));
    if (!thru) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (f = 0; f < c->nf; ++f) {
        size_t s = c->fo[f], n = c->fo[f + 1] - s, a;
        for (k = 0; k < n; ++k) {
            psimp_index vv = newv[c->cv[s + k]], l = newl[c->cl[s + k]];
            if (newl[c->cl[s + (k + n - 1) % n]] != l) continue;
            for (a = first[vv]; a < first[vv + 1]; ++a) if (items[a] == l) thru[a] = 1;
        }
    }
    for (v = 0; v < nv; ++v)
        for (k = first[v]; k < first[v + 1]; ++k) thru[k] |= (unsigned char)(q->lines[items[k]].is_boundary != 0);
    for (v = 0; v < nv; ++v) {
        size_t a, b;
        double best = -1.0;
        psimp_partition_vertex *pv = &q->vertices[v];
        pv->line0 = pv->line1 = PSIMP_NONE;
        pv->x = pv->y = 0.0;
        for (a = first[v]; a < first[v + 1]; ++a)
            for (b = a + 1; b < first[v + 1]; ++b) {
                psimp_point2 m = psimp_line2_meet(q->lines[items[a]].line, q->lines[items[b]].line);
                double score = fabs(m.w) * (thru[a] ? 4.0 : 1.0) * (thru[b] ? 4.0 : 1.0);
                if (score > best && m.w != 0.0) {
                    best = score;
                    pv->line0 = items[a]; pv->line1 = items[b];
                    pv->x = m.x / m.w; pv->y = m.y / m.w;
                }
            }
        if (pv->line0 == PSIMP_NONE) { /* one line left: not a vertex; its merges are undone */
            badv[v] = 1;
            pv->line0 = pv->line1 = items[first[v]];
        }
    }
    /* twins: sort (origin, destination) with the half-edge index, look up the reverse */
    if ((r = psimp__sort(ctx, ends, nh, 2 * sizeof(uint64_t), psimp__simplify_cmp_u64, NULL)) != PSIMP_OK) goto done;
    for (h = 0; h < nh; ++h) {
        uint64_t key = ends[2 * h], rev = (key << 32) | (key >> 32);
        size_t lo = 0, hi = nh;
        if (h > 0 && ends[2 * (h - 1)] == key) { badv[key >> 32] = 1; badv[key & 0xFFFFFFFFu] = 1; }
        while (lo < hi) {
            size_t mid = lo + (hi - lo) / 2;
            if (ends[2 * mid] < rev) lo = mid + 1;
            else hi = mid;
        }
        if (lo < nh && ends[2 * lo] == rev) q->halfedges[ends[2 * h + 1]].twin = (psimp_index)ends[2 * lo + 1];
    }
done:
    psimp__free(ctx, keys, 2 * nh * sizeof(psimp_index));
    psimp__free(ctx, vals, 2 * nh * sizeof(psimp_index));
    psimp__free(ctx, ends, nh * 2 * sizeof(uint64_t));
    psimp__free(ctx, first, (nv + 1) * sizeof(psimp_index));
    psimp__free(ctx, items, items_cap * sizeof(psimp_index));
    psimp__free(ctx, thru, items_cap);
    return r;
}

/* The rebuilt partition q from p and the merges; q's segments are p's (not copied). */
static void psimp__simplify_write_back(psimp_partition *p, const double *L, const double *P);

/* After fusions, the extra lines of every fused vertex are refitted through it (as in the
 * descent), then vertex coordinates follow: fused points become concurrent to rounding. */
static psimp_result psimp__simplify_polish(psimp_partition *q, const psimp__simplify_params *pr)
{
    psimp__simplify_work w;
    size_t i;
    psimp_result r = psimp__simplify_work_init(q, pr, &w);
    if (r == PSIMP_OK) {
        for (i = 0; i < w.nl; ++i) w.step[i] = w.cur[i] = q->lines[i].is_boundary ? 0.0 : 1.0;
        for (i = 0; i < 3; ++i) psimp__simplify_project(q, &w);
        psimp__simplify_positions(q, &w);
        psimp__simplify_write_back(q, w.L, w.P);
    }
    psimp__simplify_work_free(&w);
    return r;
}

/* Marks rebuilt vertices that cannot stay: farther than a third of the check tolerance from the
 * line of one of their edges, or on a face that is not strictly convex; then locks their merged
 * groups (vertices and lines) for the next attempt. *out_bad counts the marked vertices. */
static psimp_result psimp__simplify_lock_bad(const psimp_partition *p, psimp__simplify_merge *g,
                                             const psimp_index *newv, const psimp_index *newl,
                                             const psimp_partition *q, unsigned char *badv, size_t *out_bad)
{
    unsigned char *badl = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, q->line_count + 1, 1));
    size_t h, i, f;
    *out_bad = 0;
    if (!badl) return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < q->halfedge_count; ++h) {
        const psimp_partition_halfedge *e = &q->halfedges[h];
        psimp_index ends[2], k;
        ends[0] = e->origin; ends[1] = q->halfedges[psimp__simplify_next(q, h)].origin;
        for (k = 0; k < 2; ++k) {
            const psimp_partition_vertex *v = &q->vertices[ends[k]];
            psimp_line2 l = q->lines[e->line].line;
            if (fabs(l.a * v->x + l.b * v->y + l.c) > PSIMP_SIMPLIFY_TOLERANCE / 3.0) badv[ends[k]] = 1;
            if (e->twin == PSIMP_NONE && !q->lines[e->line].is_boundary) badv[ends[k]] = 1;
        }
    }
    for (f = 0; f < q->face_count; ++f) {
        const psimp_partition_face *fc = &q->faces[f];
        int convex = 1;
        size_t k;
        for (k = 0; k < fc->count && convex; ++k) {
            const psimp_partition_vertex *a = &q->vertices[q->halfedges[fc->first + k].origin];
            const psimp_partition_vertex *b = &q->vertices[q->halfedges[fc->first + (k + 1) % fc->count].origin];
            const psimp_partition_vertex *c = &q->vertices[q->halfedges[fc->first + (k + 2) % fc->count].origin];
            double ux = b->x - a->x, uy = b->y - a->y, vx = c->x - b->x, vy = c->y - b->y;
            double cr = ux * vy - uy * vx, nu = sqrt(ux * ux + uy * uy), nv = sqrt(vx * vx + vy * vy);
            /* the check allows 1e-9 rad beyond pi: stay just inside it */
            if (!(nu > 0.0) || !(cr >= -0.9e-9 * nu * nv) || (cr <= 0.9e-9 * nu * nv && ux * vx + uy * vy < 0.0)) convex = 0;
        }
        if (!convex)
            for (k = 0; k < fc->count; ++k) badv[q->halfedges[fc->first + k].origin] = 1;
    }
    /* faces around each vertex must cover 2 pi (pi on the box, pi / 2 at its corners) */
    {
        double *sum = PSIMP__CAST(double *, psimp__calloc_array(g->ctx, q->vertex_count + 1, sizeof(double)));
        unsigned char *box = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, q->vertex_count + 1, 1));
        if (!sum || !box) {
            psimp__free(g->ctx, sum, (q->vertex_count + 1) * sizeof(double));
            psimp__free(g->ctx, box, q->vertex_count + 1);
            psimp__free(g->ctx, badl, q->line_count + 1);
            return PSIMP_ERR_OUT_OF_MEMORY;
        }
        for (f = 0; f < q->face_count; ++f) {
            const psimp_partition_face *fc = &q->faces[f];
            size_t k;
            for (k = 0; k < fc->count; ++k) {
                const psimp_partition_halfedge *e = &q->halfedges[fc->first + k];
                const psimp_partition_vertex *o = &q->vertices[e->origin];
                const psimp_partition_vertex *d = &q->vertices[q->halfedges[fc->first + (k + 1) % fc->count].origin];
                const psimp_partition_vertex *b = &q->vertices[q->halfedges[fc->first + (k + fc->count - 1) % fc->count].origin];
                double ox = d->x - o->x, oy = d->y - o->y, ix = b->x - o->x, iy = b->y - o->y;
                double a = atan2(ox * iy - oy * ix, ox * ix + oy * iy);
                if (a < 0.0) a += 2.0 * 3.14159265358979323846;
                sum[e->origin] += a;
                if (e->twin == PSIMP_NONE) {
                    box[e->origin] = 1;
                    box[q->halfedges[fc->first + (k + 1) % fc->count].origin] = 1;
                }
            }
        }
        for (i = 0; i < q->vertex_count; ++i) {
            double want = box[i] ? 3.14159265358979323846 : 2.0 * 3.14159265358979323846;
            if (box[i] && q->lines[q->vertices[i].line0].is_boundary && q->lines[q->vertices[i].line1].is_boundary)
                want = 0.5 * 3.14159265358979323846;
            if (!(fabs(sum[i] - want) <= 1e-7)) badv[i] = 1;
        }
        psimp__free(g->ctx, sum, (q->vertex_count + 1) * sizeof(double));
        psimp__free(g->ctx, box, q->vertex_count + 1);
    }
    for (i = 0; i < q->vertex_count; ++i) *out_bad += badv[i];
    /* lock the faces around every bad vertex: the merges that broke them are nearby */
    for (f = 0; f < q->face_count && *out_bad; ++f) {
        const psimp_partition_face *fc = &q->faces[f];
        size_t k, hit = 0;
        for (k = 0; k < fc->count; ++k) hit |= badv[q->halfedges[fc->first + k].origin] == 1;
        if (!hit) continue;
        for (k = 0; k < fc->count; ++k) {
            const psimp_partition_halfedge *e = &q->halfedges[fc->first + k];
            if (!badv[e->origin]) badv[e->origin] = 2;
            badl[e->line] = 1;
        }
    }
    for (i = 0; i < p->vertex_count && *out_bad; ++i) {
        psimp_index n = newv[psimp__simplify_find(g->vpar, (psimp_index)i)];
        if (n != PSIMP_NONE && badv[n]) g->lockv[i] = 1;
    }
    for (i = 0; i < p->line_count && *out_bad; ++i) {
        psimp_index n = newl[psimp__simplify_find(g->lpar, (psimp_index)i)];
        if (n != PSIMP_NONE && badl[n]) g->lockl[i] = 1;
    }
    psimp__free(g->ctx, badl, q->line_count + 1);
    return PSIMP_OK;
}

static psimp_result psimp__simplify_rebuild(const psimp_partition *p, const psimp__simplify_params *pr,
                                            psimp__simplify_merge *g, psimp_partition *q, size_t *out_bad)
{
    psimp__simplify_cycles c0, c1;
    psimp_index *newv = NULL, *newl = NULL;
    unsigned char *badv = NULL;
    size_t i, nv = 0, nl = 0;
    psimp_result r;
    memset(&c0, 0, sizeof(c0)); memset(&c1, 0, sizeof(c1));
    c0.ctx = c1.ctx = g->ctx;
    *q = *p;
    q->lines = NULL; q->vertices = NULL; q->halfedges = NULL; q->faces = NULL; q->line_segments = NULL;
    q->line_count = q->vertex_count = q->halfedge_count = q->face_count = q->line_segment_count = 0;
    if ((r = psimp__simplify_map_faces(p, g, &c0)) != PSIMP_OK) goto done;
    if ((r = psimp__simplify_split(g, &c0, &c1)) != PSIMP_OK) goto done;
    newv = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->nv, sizeof(psimp_index)));
    newl = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, g->nl, sizeof(psimp_index)));
    if ((g->nv && !newv) || (g->nl && !newl)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < g->nv; ++i) newv[i] = PSIMP_NONE;
    for (i = 0; i < g->nl; ++i) newl[i] = PSIMP_NONE;
    for (i = 0; i < c1.n; ++i) { newv[c1.cv[i]] = 0; newl[c1.cl[i]] = 0; }
    for (i = 0; i < g->nv; ++i) if (newv[i] == 0) newv[i] = (psimp_index)nv++;
    for (i = 0; i < g->nl; ++i) if (newl[i] == 0) newl[i] = (psimp_index)nl++;
    if (c1.nf == 0) { r = PSIMP_ERR_INTERNAL; goto done; }
    if ((r = psimp__simplify_build_lines(p, g, newl, nl, q)) != PSIMP_OK) goto done;
    badv = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, nv + 1, 1));
    if (!badv) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    if ((r = psimp__simplify_build_topology(&c1, newv, newl, nv, q, badv)) != PSIMP_OK) goto done;
    if ((r = psimp__simplify_polish(q, pr)) != PSIMP_OK) goto done;
    r = psimp__simplify_lock_bad(p, g, newv, newl, q, badv, out_bad);
done:
    psimp__free(g->ctx, badv, nv + 1);
    if (r != PSIMP_OK) psimp__simplify_partition_release(q);
    psimp__simplify_cycles_free(&c0);
    psimp__simplify_cycles_free(&c1);
    psimp__free(g->ctx, newv, g->nv * sizeof(psimp_index));
    psimp__free(g->ctx, newl, g->nl * sizeof(psimp_index));
    return r;
}

/* ---- group testing over independent merge groups -------------------------- */

/* Groups of the merges decided in g: the connected components of the union-find classes, a
 * merged line class joined with every vertex on it (its geometry moves them) and vertex classes
 * with their members. comp[x] (lines 0 .. nl, vertices nl .. nl + nv) is the group of x in
 * 0 .. *ngroups (numbered by smallest element), PSIMP_NONE for elements nothing merged. */
static psimp_result psimp__simplify_groups(const psimp_partition *p, const psimp__simplify_work *w,
                                           psimp__simplify_merge *g, psimp_index *comp, size_t *ngroups)
{
    size_t nl = g->nl, nv = g->nv, n = nl + nv, i, h;
    psimp_index *par = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, n + 1, sizeof(psimp_index)));
    unsigned char *nt = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, n + 1, 1));
    *ngroups = 0;
    if (!par || !nt) {
        psimp__free(g->ctx, par, (n + 1) * sizeof(psimp_index));
        psimp__free(g->ctx, nt, n + 1);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < n; ++i) par[i] = (psimp_index)i;
#define PSIMP__SIMPLIFY_JOIN(x, y) do { psimp_index ra_ = psimp__simplify_find(par, (psimp_index)(x)), \
    rb_ = psimp__simplify_find(par, (psimp_index)(y)); \
    if (ra_ < rb_) par[rb_] = ra_; else if (rb_ < ra_) par[ra_] = rb_; } while (0)
    for (i = 0; i < nl; ++i) {
        psimp_index r = psimp__simplify_find(g->lpar, (psimp_index)i);
        if (r != i) { nt[i] = nt[r] = 1; PSIMP__SIMPLIFY_JOIN(i, r); }
    }
    for (i = 0; i < nv; ++i) {
        psimp_index r = psimp__simplify_find(g->vpar, (psimp_index)i);
        if (r != i) { nt[nl + i] = nt[nl + r] = 1; PSIMP__SIMPLIFY_JOIN(nl + i, nl + r); }
    }
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_index l = psimp__simplify_find(g->lpar, p->halfedges[h].line);
        if (!nt[l]) continue;
        PSIMP__SIMPLIFY_JOIN(l, nl + p->halfedges[h].origin);
        PSIMP__SIMPLIFY_JOIN(l, nl + w->dest[h]);
    }
#undef PSIMP__SIMPLIFY_JOIN
    /* roots are the smallest elements: numbering in index order keeps the order of the groups */
    for (i = 0; i < n; ++i) comp[i] = PSIMP_NONE;
    for (i = 0; i < n; ++i) {
        psimp_index r = psimp__simplify_find(par, (psimp_index)i);
        if (!nt[i]) continue;
        if (comp[r] == PSIMP_NONE) comp[r] = (psimp_index)(*ngroups)++;
        comp[i] = comp[r];
    }
    psimp__free(g->ctx, par, (n + 1) * sizeof(psimp_index));
    psimp__free(g->ctx, nt, n + 1);
    return PSIMP_OK;
}

/* g2 := the merges of g restricted to the groups with on[group] set; positions recomputed. */
static psimp_result psimp__simplify_restrict(const psimp_partition *p, const psimp__simplify_work *w,
                                             psimp__simplify_merge *g, const psimp_index *comp,
                                             const unsigned char *on, psimp__simplify_merge *g2)
{
    size_t i, nl = g->nl;
    psimp_result r;
    psimp__simplify_merge_free(g2);
    if ((r = psimp__simplify_merge_init(p, w, g2)) != PSIMP_OK) return r;
    g2->lockv = g->lockv; g2->lockl = g->lockl;
    for (i = 0; i < nl; ++i) {
        psimp_index rt;
        if (comp[i] == PSIMP_NONE || !on[comp[i]]) continue;
        rt = psimp__simplify_find(g->lpar, (psimp_index)i);
        g2->lpar[i] = rt;
        if (rt == i) {
            memcpy(g2->Lrep + 3 * i, g->Lrep + 3 * i, 3 * sizeof(double));
            g2->lw[i] = g->lw[i];
            g2->lb[i] = g->lb[i];
        } else {
            g2->line_merges++;
        }
    }
    for (i = 0; i < g->nv; ++i) {
        psimp_index rt;
        if (comp[nl + i] == PSIMP_NONE || !on[comp[nl + i]]) continue;
        rt = psimp__simplify_find(g->vpar, (psimp_index)i);
        g2->vpar[i] = rt;
        if (rt != i) g2->point_merges++;
    }
    return psimp__simplify_incidence(p, w, g2);
}

typedef struct psimp__simplify_bisect {
    const psimp_partition *p;
    const psimp__simplify_work *w;
    const psimp__simplify_params *pr;
    psimp__simplify_merge *g, g2;
    const psimp_index *comp;
    unsigned char *on;       /* groups accepted so far, plus the ones being tried */
    const psimp_index *order; /* the groups that are tried, in index order */
    psimp_partition best;    /* the valid rebuild of the accepted groups (empty before one) */
    int have;
    size_t line_merges, point_merges, rebuilds;
} psimp__simplify_bisect;

/* Tries the accepted groups plus groups [lo, hi): keeps them when the rebuild is valid. *ok. */
static psimp_result psimp__simplify_bisect_try(psimp__simplify_bisect *b, size_t lo, size_t hi, int *ok)
{
    psimp_partition q;
    size_t i, bad = 0;
    psimp_result r;
    *ok = 0;
    for (i = lo; i < hi; ++i) b->on[b->order[i]] = 1;
    memset(&q, 0, sizeof(q));
    r = psimp__simplify_restrict(b->p, b->w, b->g, b->comp, b->on, &b->g2);
    if (r == PSIMP_OK) {
        b->rebuilds++;
        r = psimp__simplify_rebuild(b->p, b->pr, &b->g2, &q, &bad);
        if (r == PSIMP_ERR_INTERNAL) {
            r = PSIMP_OK;
        } else if (r == PSIMP_OK) {
            r = psimp_partition_check(&q, PSIMP_SIMPLIFY_TOLERANCE, NULL);
            if (r == PSIMP_OK) *ok = 1;
            else if (r != PSIMP_ERR_OUT_OF_MEMORY) r = PSIMP_OK;
            if (!*ok) psimp__simplify_partition_release(&q);
        }
    }
    if (*ok) {
        if (b->have) psimp__simplify_partition_release(&b->best);
        b->best = q;
        b->have = 1;
        b->line_merges = b->g2.line_merges;
        b->point_merges = b->g2.point_merges;
    } else {
        for (i = lo; i < hi; ++i) b->on[b->order[i]] = 0;
    }
    return r;
}

/* Group testing: groups [lo, hi) as a whole, else each half on top of what was kept; a single
 * invalid group is dropped. known_bad: the whole range is already known to be invalid. */
static psimp_result psimp__simplify_bisect_run(psimp__simplify_bisect *b, size_t lo, size_t hi, int known_bad)
{
    psimp_result r;
    int ok = 0;
    size_t mid;
    if (lo >= hi) return PSIMP_OK;
    if (!known_bad) {
        if ((r = psimp__simplify_bisect_try(b, lo, hi, &ok)) != PSIMP_OK || ok) return r;
    }
    if (hi - lo == 1) return PSIMP_OK;
    mid = lo + (hi - lo) / 2;
    if ((r = psimp__simplify_bisect_run(b, lo, mid, 0)) != PSIMP_OK) return r;
    return psimp__simplify_bisect_run(b, mid, hi, 0);
}

/* The merges of g (whose whole rebuild is invalid) in groups, kept by group testing: the valid
 * rebuild of the kept groups goes to q (*built 1), or *built -1 when no group is valid alone. */
static psimp_result psimp__simplify_bisect_groups(const psimp_partition *p, const psimp__simplify_work *w,
                                                  const psimp__simplify_params *pr, psimp__simplify_merge *g,
                                                  psimp_partition *q, psimp_simplify_stats *st, int *built)
{
    psimp__simplify_bisect b;
    psimp_index *comp, *order = NULL;
    size_t ng = 0, n = g->nl + g->nv, no = 0, i, h;
    psimp_result r;
    int ok = 0;
    *built = -1;
    memset(&b, 0, sizeof(b));
    b.g2.ctx = g->ctx;
    comp = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, n + 1, sizeof(psimp_index)));
    if (!comp) return PSIMP_ERR_OUT_OF_MEMORY;
    r = psimp__simplify_groups(p, w, g, comp, &ng);
    if (r == PSIMP_OK && ng > 1) {
        b.on = PSIMP__CAST(unsigned char *, psimp__calloc_array(g->ctx, ng, 1));
        order = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, ng, sizeof(psimp_index)));
        if (!b.on || !order) r = PSIMP_ERR_OUT_OF_MEMORY;
        b.p = p; b.w = w; b.pr = pr; b.g = g; b.comp = comp; b.order = order;
        /* groups with a collapsed edge are required (the edge is invalid as it is): always on */
        for (h = 0; h < p->halfedge_count && r == PSIMP_OK; ++h) {
            psimp_index u = p->halfedges[h].origin, d = w->dest[h];
            const double *li = w->L + 3 * p->halfedges[h].line;
            double len = (w->P[2 * d] - w->P[2 * u]) * li[1] - (w->P[2 * d + 1] - w->P[2 * u + 1]) * li[0];
            if (fabs(len) < pr->fuse_p && comp[g->nl + u] != PSIMP_NONE) b.on[comp[g->nl + u]] = 1;
        }
        for (i = 0; i < ng; ++i) if (!b.on[i]) order[no++] = (psimp_index)i;
        /* the required groups alone first: when they are invalid no subset is tried */
        if (r == PSIMP_OK && no < ng) r = psimp__simplify_bisect_try(&b, 0, 0, &ok);
        else ok = 1;
        if (r == PSIMP_OK && ok) r = psimp__simplify_bisect_run(&b, 0, no, 1); /* all of them together are invalid */
    }
    if (r == PSIMP_OK && b.have && b.line_merges + b.point_merges > 0) {
        *q = b.best;
        b.have = 0;
        *built = 1;
        st->line_merges += b.line_merges;
        st->point_merges += b.point_merges;
        st->point_removals += g->removals;
    }
    if (b.have) psimp__simplify_partition_release(&b.best);
    psimp__simplify_merge_free(&b.g2);
    psimp__free(g->ctx, b.on, ng);
    psimp__free(g->ctx, order, ng * sizeof(psimp_index));
    psimp__free(g->ctx, comp, (n + 1) * sizeof(psimp_index));
    return r;
}

/* ---- Algorithm 1 ----------------------------------------------------------- */

/* Reductions(C, L) at one strictness (1: all the tests; 0: the eta triplets and propagation
 * only). Merged groups that would leave a vertex off its lines are locked out and the decisions
 * retried. *built: 1 when q holds a valid rebuilt partition, 0 when nothing merged, -1 when the
 * rebuild was invalid (q empty). */
static psimp_result psimp__simplify_reductions(const psimp_partition *p, const psimp__simplify_work *w,
                                               const psimp__simplify_params *pr, double strict,
                                               psimp_partition *q, psimp_simplify_stats *st, int *built)
{
    psimp__simplify_merge g;
    psimp_result r = PSIMP_OK;
    unsigned char *lockv, *lockl;
    int changed, pass, attempt;
    *built = 0;
    memset(&g, 0, sizeof(g));
    g.ctx = p->alloc_ctx;
    lockv = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->vertex_count, 1));
    lockl = PSIMP__CAST(unsigned char *, psimp__calloc_array(g.ctx, p->line_count, 1));
    if (!lockv || !lockl) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (attempt = 0; ; ++attempt) {
        size_t bad = 0;
        psimp__simplify_merge_free(&g);
        if ((r = psimp__simplify_merge_init(p, w, &g)) != PSIMP_OK) goto done;
        g.lockv = lockv; g.lockl = lockl;
        psimp__simplify_decide(p, w, pr, strict, &g);
        for (pass = 0, changed = 1; changed && pass < 100000; ++pass)
            if ((r = psimp__simplify_propagate(p, w, pr, &g, &changed)) != PSIMP_OK) goto done;
        if (g.line_merges + g.point_merges == 0) goto done;
        r = psimp__simplify_rebuild(p, pr, &g, q, &bad);
        if (r == PSIMP_ERR_INTERNAL) { r = psimp__simplify_bisect_groups(p, w, pr, &g, q, st, built); goto done; }
        if (r != PSIMP_OK) goto done;
        if (bad == 0 || attempt == 8) break;
        psimp__simplify_partition_release(q);
    }
    r = psimp_partition_check(q, PSIMP_SIMPLIFY_TOLERANCE, NULL);
    if (r == PSIMP_ERR_OUT_OF_MEMORY) { psimp__simplify_partition_release(q); goto done; }
    if (r != PSIMP_OK) {
        /* some spot is still invalid: keep the merge groups that are valid (group testing) */
        psimp__simplify_partition_release(q);
        r = psimp__simplify_bisect_groups(p, w, pr, &g, q, st, built);
        goto done;
    }
    *built = 1;
    st->line_merges += g.line_merges;
    st->point_merges += g.point_merges;
    st->point_removals += g.removals;
done:
    psimp__simplify_merge_free(&g);
    psimp__free(p->alloc_ctx, lockv, p->vertex_count);
    psimp__free(p->alloc_ctx, lockl, p->line_count);
    return r;
}

/* Replaces p's arrays (not its segments) by q's. */
static void psimp__simplify_adopt(psimp_partition *p, psimp_partition *q)
{
    psimp__simplify_partition_release(p);
    p->lines = q->lines; p->line_count = q->line_count;
    p->vertices = q->vertices; p->vertex_count = q->vertex_count;
    p->halfedges = q->halfedges; p->halfedge_count = q->halfedge_count;
    p->faces = q->faces; p->face_count = q->face_count;
    p->line_segments = q->line_segments; p->line_segment_count = q->line_segment_count;
}

static void psimp__simplify_write_back(psimp_partition *p, const double *L, const double *P)
{
    size_t i;
    for (i = 0; i < p->line_count; ++i) p->lines[i].line = psimp__simplify_L(L + 3 * i);
    for (i = 0; i < p->vertex_count; ++i) { p->vertices[i].x = P[2 * i]; p->vertices[i].y = P[2 * i + 1]; }
}

/* One outer round: descent, then reductions (strict, then eta only when the strict rebuild is
 * invalid). *reduced tells whether the partition changed combinatorially. */
static psimp_result psimp__simplify_round(psimp_partition *p, const psimp__simplify_params *pr,
                                          psimp_simplify_stats *st, double *alpha, int may_stop, int *stopped,
                                          int *reduced, double *energy)
{
    psimp__simplify_work w;
    psimp_partition q;
    double *snapL = NULL, *snapP = NULL;
    psimp_result r;
    int built = 0;
    *reduced = 0;
    memset(&q, 0, sizeof(q));
    if ((r = psimp__simplify_work_init(p, pr, &w)) != PSIMP_OK) goto done;
    snapL = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nl, 3 * sizeof(double)));
    snapP = PSIMP__CAST(double *, psimp__alloc_array(w.ctx, w.nv, 2 * sizeof(double)));
    if ((w.nl && !snapL) || (w.nv && !snapP)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    memcpy(snapL, w.L, w.nl * 3 * sizeof(double));
    memcpy(snapP, w.P, w.nv * 2 * sizeof(double));
    *stopped = psimp__simplify_descend(p, pr, &w, alpha, may_stop, st);
    psimp__simplify_write_back(p, w.L, w.P);
    *energy = psimp__simplify_eval(pr, &w, w.L, NULL);
    r = psimp__simplify_reductions(p, &w, pr, 1.0, &q, st, &built);
    if (r == PSIMP_OK && built < 0) {
        st->rejected_rounds++;
        r = psimp__simplify_reductions(p, &w, pr, 0.0, &q, st, &built);
    }
    if (r != PSIMP_OK) goto done;
    if (built > 0) {
        psimp__simplify_adopt(p, &q);
        *reduced = 1;
    } else if ((r = psimp_partition_check(p, PSIMP_SIMPLIFY_TOLERANCE, NULL)) != PSIMP_OK) {
        psimp__simplify_write_back(p, snapL, snapP); /* the descent alone left it invalid: undo */
        if (r != PSIMP_ERR_OUT_OF_MEMORY) r = PSIMP_OK;
    }
done:
    if (r != PSIMP_OK && snapL && snapP) psimp__simplify_write_back(p, snapL, snapP);
    psimp__free(w.ctx, snapL, w.nl * 3 * sizeof(double));
    psimp__free(w.ctx, snapP, w.nv * 2 * sizeof(double));
    psimp__simplify_work_free(&w);
    return r;
}

PSIMP_API psimp_result psimp_simplify(psimp_partition *p, const psimp_simplify_options *opt,
                                      psimp_simplify_stats *out_stats)
{
    psimp_simplify_options d = psimp_simplify_options_default();
    psimp__simplify_params pr;
    psimp_simplify_stats st;
    psimp_result r;
    double s2, e = 0.0, alpha;
    int round, reduced = 1, may_stop = 1, fresh = 1;
    psimp__simplify_params slow;
    const psimp__simplify_params *cur = &pr;
    memset(&st, 0, sizeof(st));
    if (out_stats) *out_stats = st;
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!opt) opt = &d;
    if ((r = psimp__simplify_params_make(opt, p, &pr)) != PSIMP_OK) return r;
    r = psimp_partition_check(p, 1e-6, NULL);
    if (r != PSIMP_OK) return r == PSIMP_ERR_OUT_OF_MEMORY ? r : PSIMP_ERR_INVALID_ARGUMENT;
    s2 = p->frame.scale * p->frame.scale;
    st.lines_in = p->line_count; st.vertices_in = p->vertex_count; st.faces_in = p->face_count;
    if ((r = psimp_simplify_energy(p, opt, &e, NULL)) != PSIMP_OK) return r;
    st.energy_before = e * s2;
    alpha = pr.alpha0;
    slow = pr;
    slow.r = sqrt(sqrt(pr.r));
    for (round = 1; round <= pr.max_rounds; ++round) {
        int stopped = 0;
        if ((r = psimp__simplify_round(p, cur, &st, &alpha, may_stop, &stopped, &reduced, &e)) != PSIMP_OK) break;
        st.iterations = round;
        if (opt->callback && opt->callback(opt->callback_user, round, e * s2, p->line_count, p->vertex_count,
                                           p->face_count, p)) { r = PSIMP_ERR_CANCELLED; break; }
        if (opt->progress && opt->progress(opt->progress_user, "simplify", (double)round / pr.max_rounds)) {
            r = PSIMP_ERR_CANCELLED;
            break;
        }
        /* Algorithm 1 ends when a whole descent, alpha0 down to alpha_min, is followed by no
         * reduction. An early stop keeps alpha (the descent goes on after the fusions); one that
         * fused nothing turns early stops off until alpha_min. */
        if (stopped) {
            if (reduced) fresh = 0; /* a stop that fused nothing leaves the descent whole */
            may_stop = reduced;
        } else {
            if (!reduced && fresh) {
                /* converged: the rounds go on with a slower schedule (r^(1/4)), which lets the
                 * coupled L1 terms of orthogonality and concurrency settle exactly */
                if (cur == &slow) break;
                cur = &slow;
            }
            alpha = pr.alpha0;
            fresh = 1;
            may_stop = 1;
        }
    }
    if (r == PSIMP_OK || r == PSIMP_ERR_CANCELLED) {
        psimp_result re = psimp_simplify_energy(p, opt, &e, NULL);
        if (re == PSIMP_OK) st.energy_after = e * s2;
        else if (r == PSIMP_OK) r = re;
    }
    st.lines_out = p->line_count; st.vertices_out = p->vertex_count; st.faces_out = p->face_count;
    if (out_stats) *out_stats = st;
    return r;
}
