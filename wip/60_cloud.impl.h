/* =========================================================================
 * >>cloud   kd-tree, normals, plane detection by region growing          [impl]
 * =========================================================================
 * The kd-tree is implicit and balanced: node i has children 2i+1 and 2i+2, splits at the median
 * (ties by input index) along the widest axis of the node's box, leaves at one depth. Detection
 * uses a column grid instead (measured faster, see below) and works in grid order (neighbours
 * are close in memory), mapping labels back at the end.
 * Decisions where the paper is silent: point normals are PCA over the point and its k neighbours;
 * the seed planarity score is lambda0 / (lambda0 + lambda1 + lambda2); a region is refitted when
 * its size doubles and once more when its growth stops (then the growth resumes); regions below
 * min_region_size give their points back; two regions are adjacent when at least min_adjacency
 * points either lie in one and have a kNN neighbour in the other, or lie in none and have kNN
 * neighbours in both (the unassigned strip along a ridge, where PCA normals blend); adjacent
 * coplanar regions then merge (psimp__cloud_merge: a noisy facade grows in fragments). */

#define PSIMP__CLOUD_LEAF 8
#define PSIMP__CLOUD_KMAX 64
#define PSIMP__CLOUD_PI 3.14159265358979323846

/* ---- kd-tree ---- */

static int psimp__cloud_less(const double *p, const psimp_index *ord, size_t a, size_t b, int ax)
{
    double va = p[3 * a + (size_t)ax], vb = p[3 * b + (size_t)ax];
    return va < vb || (va == vb && ord[a] < ord[b]);
}
static void psimp__cloud_swap(double *p, psimp_index *ord, size_t a, size_t b)
{
    double t0 = p[3 * a], t1 = p[3 * a + 1], t2 = p[3 * a + 2];
    psimp_index t = ord[a];
    p[3 * a] = p[3 * b]; p[3 * a + 1] = p[3 * b + 1]; p[3 * a + 2] = p[3 * b + 2];
    p[3 * b] = t0; p[3 * b + 1] = t1; p[3 * b + 2] = t2;
    ord[a] = ord[b]; ord[b] = t;
}
/* Quickselect: afterwards [lo, mid) < mid <= (mid, hi) in (coordinate, input index) order. */
static void psimp__cloud_select(double *p, psimp_index *ord, size_t lo, size_t hi, size_t mid, int ax)
{
    while (hi - lo > 1) {
        size_t m = lo + (hi - lo) / 2, last = hi - 1, piv, store, i;
        /* median of three as pivot, moved to the end */
        if (psimp__cloud_less(p, ord, m, lo, ax)) psimp__cloud_swap(p, ord, m, lo);
        if (psimp__cloud_less(p, ord, last, lo, ax)) psimp__cloud_swap(p, ord, last, lo);
        if (psimp__cloud_less(p, ord, m, last, ax)) psimp__cloud_swap(p, ord, m, last);
        piv = last;
        store = lo;
        for (i = lo; i < last; ++i)
            if (psimp__cloud_less(p, ord, i, piv, ax)) psimp__cloud_swap(p, ord, i, store++);
        psimp__cloud_swap(p, ord, store, last);
        if (store == mid) return;
        if (mid < store) hi = store; else lo = store + 1;
    }
}
static void psimp__cloud_build_rec(psimp_kdtree *t, size_t node, size_t lo, size_t hi, int depth)
{
    double mn[3], mx[3], best = -1.0;
    size_t i, mid = lo + (hi - lo) / 2;
    int ax = 0, a;
    if (depth == t->depth) return;
    for (a = 0; a < 3; ++a) { mn[a] = t->points[3 * lo + (size_t)a]; mx[a] = mn[a]; }
    for (i = lo; i < hi; ++i)
        for (a = 0; a < 3; ++a) {
            double v = t->points[3 * i + (size_t)a];
            if (v < mn[a]) mn[a] = v;
            if (v > mx[a]) mx[a] = v;
        }
    for (a = 0; a < 3; ++a) if (mx[a] - mn[a] > best) { best = mx[a] - mn[a]; ax = a; }
    psimp__cloud_select(t->points, t->order, lo, hi, mid, ax);
    t->axis[node] = (unsigned char)ax;
    t->split[node] = t->points[3 * mid + (size_t)ax];
    psimp__cloud_build_rec(t, 2 * node + 1, lo, mid, depth + 1);
    psimp__cloud_build_rec(t, 2 * node + 2, mid, hi, depth + 1);
}

PSIMP_API void psimp_kdtree_free(psimp_kdtree *t)
{
    if (!t) return;
    psimp__free(t->alloc_ctx, t->points, t->count * 3 * sizeof(double));
    psimp__free(t->alloc_ctx, t->order, t->count * sizeof(psimp_index));
    psimp__free(t->alloc_ctx, t->split, t->node_count * sizeof(double));
    psimp__free(t->alloc_ctx, t->axis, t->node_count);
    t->points = NULL; t->order = NULL; t->split = NULL; t->axis = NULL;
    t->count = 0; t->node_count = 0; t->depth = 0;
}

PSIMP_API psimp_result psimp_kdtree_build(const double *xyz, size_t count, void *alloc_ctx, psimp_kdtree *out)
{
    size_t i, leaves = 1;
    double c[3] = {0.0, 0.0, 0.0};
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    out->alloc_ctx = alloc_ctx;
    if (count == 0) return PSIMP_OK;
    if (!xyz) return PSIMP_ERR_INVALID_ARGUMENT;
    if (count >= (size_t)PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
    for (i = 0; i < 3 * count; ++i) {
        if (!psimp__isfinite(xyz[i])) return PSIMP_ERR_NONFINITE;
        c[i % 3] += xyz[i];
    }
    for (i = 0; i < 3; ++i) out->centre[i] = c[i] / (double)count;
    while ((count + leaves - 1) / leaves > PSIMP__CLOUD_LEAF) { leaves *= 2; out->depth++; }
    out->node_count = leaves - 1;
    out->points = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, count, 3 * sizeof(double)));
    out->order = PSIMP__CAST(psimp_index *, psimp__alloc_array(alloc_ctx, count, sizeof(psimp_index)));
    if (out->node_count) {
        out->split = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, out->node_count, sizeof(double)));
        out->axis = PSIMP__CAST(unsigned char *, psimp__alloc(alloc_ctx, out->node_count));
    }
    out->count = count;
    if (!out->points || !out->order || (out->node_count && (!out->split || !out->axis))) {
        psimp_kdtree_free(out);
        memset(out, 0, sizeof *out);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < count; ++i) {
        out->points[3 * i] = xyz[3 * i] - out->centre[0];
        out->points[3 * i + 1] = xyz[3 * i + 1] - out->centre[1];
        out->points[3 * i + 2] = xyz[3 * i + 2] - out->centre[2];
        out->order[i] = (psimp_index)i;
    }
    psimp__cloud_build_rec(out, 0, 0, count, 0);
    return PSIMP_OK;
}

/* A bounded sorted list of the best candidates (tree positions), nearest first. */
typedef struct psimp__cloud_knn {
    size_t k, n;
    double *d2;
    psimp_index *pos;
    const psimp_index *order;
} psimp__cloud_knn;

static void psimp__cloud_knn_insert(psimp__cloud_knn *h, double d2, psimp_index pos)
{
    size_t i;
    if (h->n == h->k) {
        double w = h->d2[h->n - 1];
        if (d2 > w || (d2 == w && h->order[pos] > h->order[h->pos[h->n - 1]])) return;
        i = h->n - 1;
    } else {
        i = h->n++;
    }
    while (i > 0 && (h->d2[i - 1] > d2 || (h->d2[i - 1] == d2 && h->order[h->pos[i - 1]] > h->order[pos]))) {
        h->d2[i] = h->d2[i - 1];
        h->pos[i] = h->pos[i - 1];
        --i;
    }
    h->d2[i] = d2;
    h->pos[i] = pos;
}

/* Descent with the incremental distance of q to the node's cell (Arya and Mount): rd is the
 * squared distance to the cell, off[] its per-axis offsets. */
static void psimp__cloud_knn_rec(const psimp_kdtree *t, size_t node, size_t lo, size_t hi, int depth,
                                 const double *q, psimp__cloud_knn *h, double rd, double *off)
{
    size_t mid, i, near_node, far_node, nlo, nhi, flo, fhi;
    double diff, old, frd;
    int ax;
    if (depth == t->depth) {
        for (i = lo; i < hi; ++i) {
            const double *p = t->points + 3 * i;
            double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2], d2 = dx * dx + dy * dy + dz * dz;
            if (h->n < h->k || d2 <= h->d2[h->n - 1]) psimp__cloud_knn_insert(h, d2, (psimp_index)i);
        }
        return;
    }
    mid = lo + (hi - lo) / 2;
    ax = t->axis[node];
    diff = q[ax] - t->split[node];
    if (diff < 0.0) { near_node = 2 * node + 1; nlo = lo; nhi = mid; far_node = 2 * node + 2; flo = mid; fhi = hi; }
    else { near_node = 2 * node + 2; nlo = mid; nhi = hi; far_node = 2 * node + 1; flo = lo; fhi = mid; }
    psimp__cloud_knn_rec(t, near_node, nlo, nhi, depth + 1, q, h, rd, off);
    old = off[ax];
    frd = rd - old * old + diff * diff;
    if (h->n < h->k || frd <= h->d2[h->n - 1]) {
        off[ax] = diff;
        psimp__cloud_knn_rec(t, far_node, flo, fhi, depth + 1, q, h, frd, off);
        off[ax] = old;
    }
}

/* k nearest tree positions of q (tree frame, i.e. minus centre); k <= PSIMP__CLOUD_KMAX + 1. */
static size_t psimp__cloud_knn_local(const psimp_kdtree *t, const double *q, size_t k, psimp_index *pos, double *d2)
{
    psimp__cloud_knn h;
    double off[3] = {0.0, 0.0, 0.0};
    if (t->count == 0 || k == 0) return 0;
    h.k = k; h.n = 0; h.d2 = d2; h.pos = pos; h.order = t->order;
    psimp__cloud_knn_rec(t, 0, 0, t->count, 0, q, &h, 0.0, off);
    return h.n;
}

PSIMP_API size_t psimp_kdtree_knn(const psimp_kdtree *t, const double q[3], size_t k,
                                  psimp_index *out_index, double *out_dist2)
{
    double ql[3], d2buf[PSIMP__CLOUD_KMAX + 1];
    psimp_index posbuf[PSIMP__CLOUD_KMAX + 1];
    size_t n, i;
    if (!t || !q || !out_index || t->count == 0 || k == 0) return 0;
    ql[0] = q[0] - t->centre[0]; ql[1] = q[1] - t->centre[1]; ql[2] = q[2] - t->centre[2];
    if (k > t->count) k = t->count;
    if (k <= PSIMP__CLOUD_KMAX + 1) {
        n = psimp__cloud_knn_local(t, ql, k, posbuf, d2buf);
        for (i = 0; i < n; ++i) {
            out_index[i] = t->order[posbuf[i]];
            if (out_dist2) out_dist2[i] = d2buf[i];
        }
        return n;
    }
    { /* large k: the caller's arrays are the heap (distances need somewhere to live) */
        psimp__cloud_knn h;
        double *d2 = out_dist2, off[3] = {0.0, 0.0, 0.0};
        if (!d2) return 0; /* documented: large k needs out_dist2 */
        h.k = k; h.n = 0; h.d2 = d2; h.pos = out_index; h.order = t->order;
        psimp__cloud_knn_rec(t, 0, 0, t->count, 0, ql, &h, 0.0, off);
        for (i = 0; i < h.n; ++i) out_index[i] = t->order[out_index[i]];
        return h.n;
    }
}

static size_t psimp__cloud_radius_rec(const psimp_kdtree *t, size_t node, size_t lo, size_t hi, int depth,
                                      const double *q, double r2, double r, psimp_index *out, size_t cap, size_t n)
{
    size_t mid, i;
    double diff;
    if (depth == t->depth) {
        for (i = lo; i < hi; ++i) {
            const double *p = t->points + 3 * i;
            double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
            if (dx * dx + dy * dy + dz * dz <= r2) {
                if (n < cap) out[n] = t->order[i];
                n++;
            }
        }
        return n;
    }
    mid = lo + (hi - lo) / 2;
    diff = q[t->axis[node]] - t->split[node];
    if (diff <= r) n = psimp__cloud_radius_rec(t, 2 * node + 1, lo, mid, depth + 1, q, r2, r, out, cap, n);
    if (diff >= -r) n = psimp__cloud_radius_rec(t, 2 * node + 2, mid, hi, depth + 1, q, r2, r, out, cap, n);
    return n;
}

PSIMP_API size_t psimp_kdtree_radius(const psimp_kdtree *t, const double q[3], double radius,
                                     psimp_index *out_index, size_t cap)
{
    double ql[3];
    if (!t || !q || t->count == 0 || !(radius >= 0.0)) return 0;
    if (!out_index) cap = 0;
    ql[0] = q[0] - t->centre[0]; ql[1] = q[1] - t->centre[1]; ql[2] = q[2] - t->centre[2];
    return psimp__cloud_radius_rec(t, 0, 0, t->count, 0, ql, radius * radius, radius, out_index, cap, 0);
}

/* ---- PCA ---- */

/* Eigen-decomposition of the symmetric 3x3 matrix c = (xx, xy, xz, yy, yz, zz) by cyclic Jacobi:
 * w ascending, v[i] the unit eigenvector of w[i]. Deterministic and robust near degeneracy. */
static void psimp__cloud_eigen3(const double c[6], double w[3], double v[3][3])
{
    double a[3][3], V[3][3];
    int sweep, p, q, k, i, j;
    static const int P[3] = {0, 0, 1}, Q[3] = {1, 2, 2};
    a[0][0] = c[0]; a[0][1] = a[1][0] = c[1]; a[0][2] = a[2][0] = c[2];
    a[1][1] = c[3]; a[1][2] = a[2][1] = c[4]; a[2][2] = c[5];
    for (i = 0; i < 3; ++i) for (j = 0; j < 3; ++j) V[i][j] = i == j ? 1.0 : 0.0;
    for (sweep = 0; sweep < 32; ++sweep) {
        double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        double dia = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if (off <= 1e-30 * dia || off == 0.0) break;
        for (k = 0; k < 3; ++k) {
            double apq, theta, t, cs, sn, tau;
            p = P[k]; q = Q[k];
            apq = a[p][q];
            if (apq == 0.0) continue;
            theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            if (fabs(theta) > 1e150) t = 0.5 / theta;
            else t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
            cs = 1.0 / sqrt(t * t + 1.0);
            sn = t * cs;
            tau = sn / (1.0 + cs);
            a[p][p] -= t * apq;
            a[q][q] += t * apq;
            a[p][q] = a[q][p] = 0.0;
            for (i = 0; i < 3; ++i) {
                double aip, aiq, vip, viq;
                if (i != p && i != q) {
                    aip = a[i][p]; aiq = a[i][q];
                    a[i][p] = a[p][i] = aip - sn * (aiq + tau * aip);
                    a[i][q] = a[q][i] = aiq + sn * (aip - tau * aiq);
                }
                vip = V[i][p]; viq = V[i][q];
                V[i][p] = vip - sn * (viq + tau * vip);
                V[i][q] = viq + sn * (vip - tau * viq);
            }
        }
    }
    {   /* sort ascending, eigenvectors are V's columns */
        int idx[3] = {0, 1, 2}, t;
        for (i = 0; i < 2; ++i)
            for (j = 0; j < 2 - i; ++j)
                if (a[idx[j]][idx[j]] > a[idx[j + 1]][idx[j + 1]]) { t = idx[j]; idx[j] = idx[j + 1]; idx[j + 1] = t; }
        for (i = 0; i < 3; ++i) {
            double nrm;
            w[i] = a[idx[i]][idx[i]];
            for (j = 0; j < 3; ++j) v[i][j] = V[j][idx[i]];
            nrm = sqrt(v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2]);
            if (nrm > 0.0) for (j = 0; j < 3; ++j) v[i][j] /= nrm;
        }
    }
}

/* Smallest eigenpair of the symmetric 3x3 matrix c in closed form (trigonometric eigenvalues,
 * eigenvector from the largest cross product of two rows of c - w0 I): ~5x faster than Jacobi,
 * used for the per-point normals. Returns 0 when that is ill-conditioned (the caller then uses
 * Jacobi). w: eigenvalues ascending. */
static int psimp__cloud_eigen3_fast(const double c[6], double w[3], double *v0)
{
    double p1 = c[1] * c[1] + c[2] * c[2] + c[4] * c[4], q = (c[0] + c[3] + c[5]) / 3.0, p2, p, b[6], r, phi;
    double m[3][3], x[3][3], best = 0.0, n2, scale;
    int i, bi = 0;
    p2 = (c[0] - q) * (c[0] - q) + (c[3] - q) * (c[3] - q) + (c[5] - q) * (c[5] - q) + 2.0 * p1;
    if (!(p2 > 0.0)) return 0;
    p = sqrt(p2 / 6.0);
    b[0] = (c[0] - q) / p; b[1] = c[1] / p; b[2] = c[2] / p; b[3] = (c[3] - q) / p; b[4] = c[4] / p; b[5] = (c[5] - q) / p;
    r = 0.5 * (b[0] * (b[3] * b[5] - b[4] * b[4]) - b[1] * (b[1] * b[5] - b[4] * b[2]) + b[2] * (b[1] * b[4] - b[3] * b[2]));
    r = r < -1.0 ? -1.0 : r > 1.0 ? 1.0 : r;
    phi = acos(r) / 3.0;
    w[2] = q + 2.0 * p * cos(phi);
    w[0] = q + 2.0 * p * cos(phi + 2.0943951023931953);
    w[1] = 3.0 * q - w[0] - w[2];
    m[0][0] = c[0] - w[0]; m[0][1] = c[1]; m[0][2] = c[2];
    m[1][0] = c[1]; m[1][1] = c[3] - w[0]; m[1][2] = c[4];
    m[2][0] = c[2]; m[2][1] = c[4]; m[2][2] = c[5] - w[0];
    for (i = 0; i < 3; ++i) {
        const double *a = m[i], *d = m[(i + 1) % 3];
        x[i][0] = a[1] * d[2] - a[2] * d[1]; x[i][1] = a[2] * d[0] - a[0] * d[2]; x[i][2] = a[0] * d[1] - a[1] * d[0];
        n2 = x[i][0] * x[i][0] + x[i][1] * x[i][1] + x[i][2] * x[i][2];
        if (n2 > best) { best = n2; bi = i; }
    }
    scale = (w[2] - w[0]) * (w[1] - w[0]);
    if (!(best > 1e-12 * scale * scale) || !(w[1] - w[0] > 1e-6 * (w[2] > 0.0 ? w[2] : 1.0))) return 0;
    n2 = sqrt(best);
    v0[0] = x[bi][0] / n2; v0[1] = x[bi][1] / n2; v0[2] = x[bi][2] / n2;
    return 1;
}

/* Running sums for a plane fit, relative to an origin o (cancellation stays small). */
typedef struct psimp__cloud_acc { double o[3], n, s[3], ss[6]; } psimp__cloud_acc;

static void psimp__cloud_acc_init(psimp__cloud_acc *a, const double *o)
{
    memset(a, 0, sizeof *a);
    a->o[0] = o[0]; a->o[1] = o[1]; a->o[2] = o[2];
}
static void psimp__cloud_acc_add(psimp__cloud_acc *a, const double *p)
{
    double x = p[0] - a->o[0], y = p[1] - a->o[1], z = p[2] - a->o[2];
    a->n += 1.0;
    a->s[0] += x; a->s[1] += y; a->s[2] += z;
    a->ss[0] += x * x; a->ss[1] += x * y; a->ss[2] += x * z;
    a->ss[3] += y * y; a->ss[4] += y * z; a->ss[5] += z * z;
}
/* Least-squares plane: unit normal (sign of `hint`), centroid; returns lambda0/(sum), or 1 when
 * degenerate; w (may be NULL) gets the eigenvalues (variances, m^2). */
static double psimp__cloud_acc_fit(const psimp__cloud_acc *a, const double *hint, double *nrm, double *cen, double *w)
{
    double m[3], c[6], ww[3], v[3][3], sum, h[3] = {0.0, 0.0, 1.0};
    int i;
    if (hint) { h[0] = hint[0]; h[1] = hint[1]; h[2] = hint[2]; } /* hint may alias nrm */
    if (a->n <= 0.0) return 1.0;
    for (i = 0; i < 3; ++i) m[i] = a->s[i] / a->n;
    c[0] = a->ss[0] / a->n - m[0] * m[0]; c[1] = a->ss[1] / a->n - m[0] * m[1];
    c[2] = a->ss[2] / a->n - m[0] * m[2]; c[3] = a->ss[3] / a->n - m[1] * m[1];
    c[4] = a->ss[4] / a->n - m[1] * m[2]; c[5] = a->ss[5] / a->n - m[2] * m[2];
    psimp__cloud_eigen3(c, ww, v);
    for (i = 0; i < 3; ++i) cen[i] = a->o[i] + m[i];
    if (w) { w[0] = ww[0]; w[1] = ww[1]; w[2] = ww[2]; }
    sum = ww[0] + ww[1] + ww[2];
    if (!(sum > 0.0) || ww[1] <= 1e-12 * sum) { /* a point or a line: no plane */
        nrm[0] = h[0]; nrm[1] = h[1]; nrm[2] = h[2];
        return 1.0;
    }
    for (i = 0; i < 3; ++i) nrm[i] = v[0][i];
    if (hint && nrm[0] * h[0] + nrm[1] * h[1] + nrm[2] * h[2] < 0.0)
        for (i = 0; i < 3; ++i) nrm[i] = -nrm[i];
    return ww[0] > 0.0 ? ww[0] / sum : 0.0;
}

/* ---- column grid (the index of the detection pipeline) ----
 * Measured on 0.2 M airborne points, k = 10: the kd-tree above needs ~1.2 us a query (~100
 * distances) plus its build; square xy columns of side ~ the radius of k points, each sorted by
 * z and scanned outwards from the query's z, need a third of the distances and no tree. Exact
 * kNN with the kd-tree's tie rule (distance, then input index). */
typedef struct psimp__cloud_grid {
    size_t count, nx, ny;
    double *points;          /* 3 * count, grid order (rows of columns, z within a column), minus centre */
    psimp_index *order;      /* grid position -> input index */
    psimp_index *start;      /* nx * ny + 1 column starts */
    double centre[3], x0, y0, cell;
    void *ctx;
} psimp__cloud_grid;

static void psimp__cloud_grid_free(psimp__cloud_grid *g)
{
    psimp__free(g->ctx, g->points, g->count * 3 * sizeof(double));
    psimp__free(g->ctx, g->order, g->count * sizeof(psimp_index));
    if (g->start) psimp__free(g->ctx, g->start, (g->nx * g->ny + 1) * sizeof(psimp_index));
    g->points = NULL; g->order = NULL; g->start = NULL;
}

static size_t psimp__cloud_grid_col(const psimp__cloud_grid *g, double x, double y)
{
    double fx = (x - g->x0) / g->cell, fy = (y - g->y0) / g->cell;
    size_t ix = fx <= 0.0 ? 0 : (size_t)fx, iy = fy <= 0.0 ? 0 : (size_t)fy;
    if (ix >= g->nx) ix = g->nx - 1;
    if (iy >= g->ny) iy = g->ny - 1;
    return iy * g->nx + ix;
}

/* Allocates the column starts for cell size c and counts points per column (start[col + 1]);
 * returns the number of occupied columns, or 0 when out of memory. */
static size_t psimp__cloud_grid_count(psimp__cloud_grid *g, const double *xyz, size_t n, double c, double w, double h)
{
    size_t i, occ = 0, cells;
    if (g->start) psimp__free(g->ctx, g->start, (g->nx * g->ny + 1) * sizeof(psimp_index));
    g->cell = c;
    g->nx = (size_t)(w / c) + 1;
    g->ny = (size_t)(h / c) + 1;
    cells = g->nx * g->ny;
    g->start = PSIMP__CAST(psimp_index *, psimp__calloc_array(g->ctx, cells + 1, sizeof(psimp_index)));
    if (!g->start) return 0;
    for (i = 0; i < n; ++i) {
        size_t col = psimp__cloud_grid_col(g, xyz[3 * i] - g->centre[0], xyz[3 * i + 1] - g->centre[1]);
        if (g->start[col + 1]++ == 0) occ++;
    }
    return occ;
}

typedef struct psimp__cloud_zctx { const double *xyz; } psimp__cloud_zctx;
static int psimp__cloud_cmp_z(const void *a, const void *b, void *ctx)
{
    const double *xyz = PSIMP__CAST(const psimp__cloud_zctx *, ctx)->xyz;
    psimp_index x = *PSIMP__CAST(const psimp_index *, a), y = *PSIMP__CAST(const psimp_index *, b);
    double zx = xyz[3 * (size_t)x + 2], zy = xyz[3 * (size_t)y + 2];
    if (zx != zy) return zx < zy ? -1 : 1;
    return x < y ? -1 : x > y ? 1 : 0;
}

/* Builds the grid over xyz (validated finite, n < 2^32 - 1, n > 0). */
static psimp_result psimp__cloud_grid_build(psimp__cloud_grid *g, const double *xyz, size_t n, size_t k)
{
    double mn[2], mx[2], c, w, h, cmin;
    size_t i, round, occ, cells;
    psimp__cloud_zctx zc;
    zc.xyz = xyz;
    memset(g->centre, 0, sizeof g->centre);
    for (i = 0; i < n; ++i) { g->centre[0] += xyz[3 * i]; g->centre[1] += xyz[3 * i + 1]; g->centre[2] += xyz[3 * i + 2]; }
    for (i = 0; i < 3; ++i) g->centre[i] /= (double)n;
    mn[0] = mx[0] = xyz[0] - g->centre[0]; mn[1] = mx[1] = xyz[1] - g->centre[1];
    for (i = 0; i < n; ++i) {
        double x = xyz[3 * i] - g->centre[0], y = xyz[3 * i + 1] - g->centre[1];
        if (x < mn[0]) mn[0] = x;
        if (x > mx[0]) mx[0] = x;
        if (y < mn[1]) mn[1] = y;
        if (y > mx[1]) mx[1] = y;
    }
    g->x0 = mn[0]; g->y0 = mn[1];
    w = mx[0] - mn[0]; h = mx[1] - mn[1];
    cmin = sqrt(w * h / (4.0 * (double)n + 1024.0));
    if (w / 1e6 > cmin) cmin = w / 1e6; /* keeps nx, ny finite for line-like clouds */
    if (h / 1e6 > cmin) cmin = h / 1e6;
    c = sqrt((w > 0.0 ? w : 1.0) * (h > 0.0 ? h : 1.0) / (double)n);
    if (c < cmin) c = cmin;
    if (!(c > 0.0)) c = 1.0;
    for (round = 0; round < 3; ++round) {
        occ = psimp__cloud_grid_count(g, xyz, n, c, w, h);
        if (!occ) return PSIMP_ERR_OUT_OF_MEMORY;
        if (round == 2) break;
        /* radius of k points at the density over the occupied area */
        c = sqrt((double)k * (double)occ * c * c / (PSIMP__CLOUD_PI * (double)n));
        if (c < cmin) c = cmin;
        if (!(c > 0.0)) c = g->cell;
    }
    cells = g->nx * g->ny;
    for (i = 0; i < cells; ++i) g->start[i + 1] += g->start[i];
    g->order = PSIMP__CAST(psimp_index *, psimp__alloc_array(g->ctx, n, sizeof(psimp_index)));
    g->points = PSIMP__CAST(double *, psimp__alloc_array(g->ctx, n, 3 * sizeof(double)));
    if (!g->order || !g->points) return PSIMP_ERR_OUT_OF_MEMORY;
    g->count = n;
    for (i = 0; i < n; ++i) { /* scatter; start[col] is the next free slot, restored below */
        size_t col = psimp__cloud_grid_col(g, xyz[3 * i] - g->centre[0], xyz[3 * i + 1] - g->centre[1]);
        g->order[g->start[col]++] = (psimp_index)i;
    }
    for (i = cells; i > 0; --i) g->start[i] = g->start[i - 1];
    g->start[0] = 0;
    for (i = 0; i < cells; ++i) {
        size_t lo = g->start[i], hi = g->start[i + 1], a, b;
        if (hi - lo > 32) {
            if (psimp__sort(g->ctx, g->order + lo, hi - lo, sizeof(psimp_index), psimp__cloud_cmp_z, &zc) != PSIMP_OK)
                return PSIMP_ERR_OUT_OF_MEMORY;
            continue;
        }
        for (a = lo + 1; a < hi; ++a) {
            psimp_index v = g->order[a];
            for (b = a; b > lo && psimp__cloud_cmp_z(&g->order[b - 1], &v, &zc) > 0; --b)
                g->order[b] = g->order[b - 1];
            g->order[b] = v;
        }
    }
    for (i = 0; i < n; ++i) {
        const double *p = xyz + 3 * (size_t)g->order[i];
        g->points[3 * i] = p[0] - g->centre[0];
        g->points[3 * i + 1] = p[1] - g->centre[1];
        g->points[3 * i + 2] = p[2] - g->centre[2];
    }
    return PSIMP_OK;
}

/* Scans column col outwards from q's z; skips it when its xy box is beyond the current worst. */
static void psimp__cloud_grid_scan(const psimp__cloud_grid *g, size_t ix, size_t iy, const double *q, psimp__cloud_knn *h)
{
    size_t col = iy * g->nx + ix, lo = g->start[col], hi = g->start[col + 1], a, b, m;
    double bx0 = g->x0 + (double)ix * g->cell, by0 = g->y0 + (double)iy * g->cell, dx = 0.0, dy = 0.0;
    const double *P = g->points;
    if (lo == hi) return;
    if (q[0] < bx0) dx = bx0 - q[0]; else if (q[0] > bx0 + g->cell) dx = q[0] - bx0 - g->cell;
    if (q[1] < by0) dy = by0 - q[1]; else if (q[1] > by0 + g->cell) dy = q[1] - by0 - g->cell;
    if (h->n == h->k && dx * dx + dy * dy > h->d2[h->n - 1]) return;
    a = lo; b = hi; /* first position with z >= q z */
    while (a < b) { m = a + (b - a) / 2; if (P[3 * m + 2] < q[2]) a = m + 1; else b = m; }
    for (m = a; m < hi; ++m) {
        double ex = P[3 * m] - q[0], ey = P[3 * m + 1] - q[1], ez = P[3 * m + 2] - q[2], d2;
        if (h->n == h->k && ez * ez > h->d2[h->n - 1]) break;
        d2 = ex * ex + ey * ey + ez * ez;
        if (h->n < h->k || d2 <= h->d2[h->n - 1]) psimp__cloud_knn_insert(h, d2, (psimp_index)m);
    }
    for (m = a; m > lo; --m) {
        double ex = P[3 * (m - 1)] - q[0], ey = P[3 * (m - 1) + 1] - q[1], ez = P[3 * (m - 1) + 2] - q[2], d2;
        if (h->n == h->k && ez * ez > h->d2[h->n - 1]) break;
        d2 = ex * ex + ey * ey + ez * ez;
        if (h->n < h->k || d2 <= h->d2[h->n - 1]) psimp__cloud_knn_insert(h, d2, (psimp_index)(m - 1));
    }
}

/* Continues an exact k-nearest search of q (grid frame) in h with the rings of columns at
 * Chebyshev distance r0, r0 + 1, ... from q's column (rings below r0 are already in h). */
static size_t psimp__cloud_grid_rings(const psimp__cloud_grid *g, const double *q, psimp__cloud_knn *h, size_t r0)
{
    size_t col = psimp__cloud_grid_col(g, q[0], q[1]), cx = col % g->nx, cy = col / g->nx, r, i;
    double fx = q[0] - (g->x0 + (double)cx * g->cell), fy = q[1] - (g->y0 + (double)cy * g->cell), m;
    /* distance from q to its own column's border */
    m = fx; if (g->cell - fx < m) m = g->cell - fx;
    if (fy < m) m = fy;
    if (g->cell - fy < m) m = g->cell - fy;
    if (m < 0.0) m = 0.0;
    for (r = r0;; ++r) {
        double gr;
        if (r == 0) psimp__cloud_grid_scan(g, cx, cy, q, h);
        else {
            size_t x0 = cx >= r ? cx - r : 0, x1 = cx + r < g->nx ? cx + r : g->nx - 1;
            size_t y0 = cy >= r ? cy - r : 0, y1 = cy + r < g->ny ? cy + r : g->ny - 1;
            if (cy >= r) for (i = x0; i <= x1; ++i) psimp__cloud_grid_scan(g, i, cy - r, q, h);
            if (cy + r < g->ny) for (i = x0; i <= x1; ++i) psimp__cloud_grid_scan(g, i, cy + r, q, h);
            if (cx >= r) for (i = y0; i <= y1; ++i) if (i != cy - r && i != cy + r) psimp__cloud_grid_scan(g, cx - r, i, q, h);
            if (cx + r < g->nx) for (i = y0; i <= y1; ++i) if (i != cy - r && i != cy + r) psimp__cloud_grid_scan(g, cx + r, i, q, h);
        }
        if (cx < r + 1 && cy < r + 1 && cx + r + 1 >= g->nx && cy + r + 1 >= g->ny) break; /* whole grid seen */
        gr = (double)r * g->cell + m;
        if (h->n == h->k && h->d2[h->n - 1] < gr * gr) break;
    }
    return h->n;
}

/* Exact k nearest grid positions of q (grid frame), rings of columns outwards. */
static size_t psimp__cloud_grid_knn(const psimp__cloud_grid *g, const double *q, size_t k, psimp_index *pos, double *d2)
{
    psimp__cloud_knn h;
    h.k = k; h.n = 0; h.d2 = d2; h.pos = pos; h.order = g->order;
    return psimp__cloud_grid_rings(g, q, &h, 0);
}

/* The per-point fit: like psimp__cloud_acc_fit (no hint, no centroid) with the closed form. */
static double psimp__cloud_acc_fit_fast(const psimp__cloud_acc *a, double *nrm, double *w)
{
    double m[3], c[6], sum, cen[3];
    int i;
    if (a->n <= 0.0) return 1.0;
    for (i = 0; i < 3; ++i) m[i] = a->s[i] / a->n;
    c[0] = a->ss[0] / a->n - m[0] * m[0]; c[1] = a->ss[1] / a->n - m[0] * m[1];
    c[2] = a->ss[2] / a->n - m[0] * m[2]; c[3] = a->ss[3] / a->n - m[1] * m[1];
    c[4] = a->ss[4] / a->n - m[1] * m[2]; c[5] = a->ss[5] / a->n - m[2] * m[2];
    if (!psimp__cloud_eigen3_fast(c, w, nrm)) return psimp__cloud_acc_fit(a, NULL, nrm, cen, w);
    sum = w[0] + w[1] + w[2];
    if (!(sum > 0.0)) return 1.0;
    return w[0] > 0.0 ? w[0] / sum : 0.0;
}

/* ---- plane detection ---- */

typedef struct psimp__cloud_run {
    const psimp_pointcloud *cloud;
    psimp__cloud_grid grid;
    size_t n, k, min_size, min_adj;
    psimp_index *nbr;        /* n * k tree positions, PSIMP_NONE padded */
    float *normal;           /* 3 * n */
    float *score;            /* n */
    int32_t *lab;            /* n, tree order */
    psimp_index *queue;      /* n */
    double *samples;         /* 2 * nsamples: k-th neighbour distance, PCA residual */
    size_t nsamples, stride;
    double spacing, noise, eps, cos_th, rk_median;
    int use_file_normals, orient_up;
    const psimp_plane_options *opt;
    psimp_detected_plane *planes;
    size_t plane_count, plane_cap;
    void *ctx;
} psimp__cloud_run;

static int psimp__cloud_progress(const psimp_plane_options *o, const char *stage, double f)
{
    return o->progress && o->progress(o->progress_user, stage, f) != 0;
}

/* kNN graph, PCA normals, planarity; samples for the spacing and noise estimates. */
/* kNN of grid position i by brute force over the 3 x 3 columns around its own (three contiguous
 * position ranges rg[0..5]), then the rings beyond while that is not proven exact. */
static size_t psimp__cloud_knn_block(const psimp__cloud_grid *g, size_t i, const size_t *rg, size_t k,
                                     psimp_index *pos, double *d2)
{
    const double *q = g->points + 3 * i, *P = g->points;
    psimp__cloud_knn h;
    size_t r, m, col = psimp__cloud_grid_col(g, q[0], q[1]);
    double fx = q[0] - (g->x0 + (double)(col % g->nx) * g->cell), fy = q[1] - (g->y0 + (double)(col / g->nx) * g->cell), b;
    h.k = k; h.n = 0; h.d2 = d2; h.pos = pos; h.order = g->order;
    for (r = 0; r < 3; ++r)
        for (m = rg[2 * r]; m < rg[2 * r + 1]; ++m) {
            double ex = P[3 * m] - q[0], ey = P[3 * m + 1] - q[1], ez = P[3 * m + 2] - q[2], dd = ex * ex + ey * ey + ez * ez;
            if (h.n < h.k || dd <= h.d2[h.n - 1]) psimp__cloud_knn_insert(&h, dd, (psimp_index)m);
        }
    b = fx; if (g->cell - fx < b) b = g->cell - fx;
    if (fy < b) b = fy;
    if (g->cell - fy < b) b = g->cell - fy;
    b += g->cell; /* every point outside the block is at least this far */
    if (h.n < h.k || !(h.d2[h.n - 1] < b * b)) return psimp__cloud_grid_rings(g, q, &h, 2);
    return h.n;
}

/* kNN graph, PCA normals, planarity; samples for the spacing and noise estimates. Column by
 * column: the 3 x 3 block around a column is three contiguous ranges of positions. */
static psimp_result psimp__cloud_neighbours(psimp__cloud_run *R)
{
    size_t i, j, k = R->k, n = R->n, ns = 0, col, cells;
    psimp_index pos[PSIMP__CLOUD_KMAX + 1];
    double d2[PSIMP__CLOUD_KMAX + 1];
    const psimp__cloud_grid *t = &R->grid;
    cells = t->nx * t->ny;
    for (col = 0; col < cells; ++col) {
        size_t lo = t->start[col], hi = t->start[col + 1], ix = col % t->nx, iy = col / t->nx, rg[6], total = 0, r;
        if (lo == hi) continue;
        for (r = 0; r < 3; ++r) { /* the own row first: near candidates tighten the bound early */
            size_t row = iy + (r == 0 ? 1 : r == 1 ? 0 : 2), c0 = ix > 0 ? ix - 1 : 0, c1 = ix + 1 < t->nx ? ix + 1 : t->nx - 1;
            rg[2 * r] = rg[2 * r + 1] = 0;
            if (row < 1 || row - 1 >= t->ny) continue;
            rg[2 * r] = t->start[(row - 1) * t->nx + c0];
            rg[2 * r + 1] = t->start[(row - 1) * t->nx + c1 + 1];
            total += rg[2 * r + 1] - rg[2 * r];
        }
        for (i = lo; i < hi; ++i) {
            const double *q = t->points + 3 * i;
            size_t got = 0, m = 0;
            psimp__cloud_acc acc;
            double nrm[3], w[3], sc, rk = 0.0;
            if ((i & 65535u) == 0 && psimp__cloud_progress(R->opt, "normals", (double)i / (double)n))
                return PSIMP_ERR_CANCELLED;
            if (total <= 160) got = psimp__cloud_knn_block(t, i, rg, k + 1, pos, d2);
            else got = psimp__cloud_grid_knn(t, q, k + 1, pos, d2);
            psimp__cloud_acc_init(&acc, q);
            psimp__cloud_acc_add(&acc, q);
            for (j = 0; j < got; ++j) {
                if (pos[j] == (psimp_index)i || m == k) continue;
                R->nbr[i * k + m++] = pos[j];
                psimp__cloud_acc_add(&acc, t->points + 3 * (size_t)pos[j]);
                rk = d2[j];
            }
            for (j = m; j < k; ++j) R->nbr[i * k + j] = PSIMP_NONE;
            sc = psimp__cloud_acc_fit_fast(&acc, nrm, w);
            if (R->use_file_normals) {
                const double *fn = R->cloud->normals + 3 * (size_t)t->order[i];
                double len = sqrt(fn[0] * fn[0] + fn[1] * fn[1] + fn[2] * fn[2]);
                if (len > 0.0 && psimp__isfinite(len)) { nrm[0] = fn[0] / len; nrm[1] = fn[1] / len; nrm[2] = fn[2] / len; }
            }
            if (R->orient_up && nrm[2] < 0.0) { nrm[0] = -nrm[0]; nrm[1] = -nrm[1]; nrm[2] = -nrm[2]; }
            R->normal[3 * i] = (float)nrm[0]; R->normal[3 * i + 1] = (float)nrm[1]; R->normal[3 * i + 2] = (float)nrm[2];
            R->score[i] = (float)sc;
            if (i % R->stride == 0 && ns < R->nsamples && m == k) {
                R->samples[2 * ns] = sqrt(rk);
                R->samples[2 * ns + 1] = sqrt(w[0] > 0.0 ? w[0] : 0.0);
                ns++;
            }
        }
    }
    R->nsamples = ns;
    return PSIMP_OK;
}

static int psimp__cloud_cmp_double(const void *a, const void *b, void *ctx)
{
    double x = *PSIMP__CAST(const double *, a), y = *PSIMP__CAST(const double *, b);
    (void)ctx;
    return x < y ? -1 : x > y ? 1 : 0;
}

/* Median of the samples' column `col` (sorted in place). */
static psimp_result psimp__cloud_median(psimp__cloud_run *R, int col, double *out)
{
    size_t i, n = R->nsamples;
    double *tmp;
    psimp_result r;
    *out = 0.0;
    if (n == 0) return PSIMP_OK;
    tmp = PSIMP__CAST(double *, psimp__alloc_array(R->ctx, n, sizeof(double)));
    if (!tmp) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < n; ++i) tmp[i] = R->samples[2 * i + (size_t)col];
    r = psimp__sort(R->ctx, tmp, n, sizeof(double), psimp__cloud_cmp_double, NULL);
    if (r == PSIMP_OK) *out = tmp[n / 2];
    psimp__free(R->ctx, tmp, n * sizeof(double));
    return r;
}

/* Spacing, noise and thresholds: given, or derived from the samples. */
static psimp_result psimp__cloud_scales(psimp__cloud_run *R)
{
    const psimp_plane_options *o = R->opt;
    double rk, res, th, sig_th;
    psimp_result r = psimp__cloud_median(R, 0, &rk);
    if (r == PSIMP_OK) r = psimp__cloud_median(R, 1, &res);
    if (r != PSIMP_OK) return r;
    R->rk_median = rk;
    R->spacing = o->spacing > 0.0 ? o->spacing : rk * sqrt(PSIMP__CLOUD_PI / (double)R->k);
    /* k + 1 points fitted by a plane (3 parameters): unbias the residual */
    R->noise = o->noise > 0.0 ? o->noise : res * sqrt((double)(R->k + 1) / (double)(R->k - 2));
    R->eps = o->distance_threshold > 0.0 ? o->distance_threshold : 3.0 * R->noise;
    if (o->distance_threshold <= 0.0 && R->eps < 0.1 * R->spacing) R->eps = 0.1 * R->spacing;
    if (!(R->eps > 0.0)) R->eps = 1e-9;
    if (o->normal_threshold > 0.0) th = o->normal_threshold;
    else {
        /* angular noise of a PCA normal over k points of radius rk: noise / (rk sqrt(k / 2)) */
        sig_th = rk > 0.0 ? atan(R->noise / (rk * sqrt(0.5 * (double)R->k))) : 0.0;
        th = 5.0 * sig_th * 180.0 / PSIMP__CLOUD_PI;
        if (th < 15.0) th = 15.0;
        if (th > 45.0) th = 45.0;
    }
    if (th > 89.0) th = 89.0;
    R->cos_th = cos(th * PSIMP__CLOUD_PI / 180.0);
    return PSIMP_OK;
}

typedef struct psimp__cloud_seed { float score; psimp_index pos; } psimp__cloud_seed;
static int psimp__cloud_cmp_seed(const void *a, const void *b, void *ctx)
{
    const psimp__cloud_seed *x = PSIMP__CAST(const psimp__cloud_seed *, a);
    const psimp__cloud_seed *y = PSIMP__CAST(const psimp__cloud_seed *, b);
    (void)ctx;
    if (x->score != y->score) return x->score < y->score ? -1 : 1;
    return x->pos < y->pos ? -1 : x->pos > y->pos ? 1 : 0;
}

/* Seeds by (score, position): an LSD radix sort on the float bits (scores are >= 0, so the bits
 * order like the values; stable, so ties keep position order) for large n, else the merge sort. */
static psimp_result psimp__cloud_sort_seeds(void *ctx, psimp__cloud_seed *seeds, size_t n)
{
    psimp__cloud_seed *tmp;
    size_t *cnt, i, pass;
    if (n < 65536) return psimp__sort(ctx, seeds, n, sizeof *seeds, psimp__cloud_cmp_seed, NULL);
    tmp = PSIMP__CAST(psimp__cloud_seed *, psimp__alloc_array(ctx, n, sizeof *tmp));
    cnt = PSIMP__CAST(size_t *, psimp__alloc_array(ctx, 65536, sizeof(size_t)));
    if (!tmp || !cnt) {
        psimp__free(ctx, tmp, tmp ? n * sizeof *tmp : 0);
        psimp__free(ctx, cnt, cnt ? 65536 * sizeof(size_t) : 0);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (pass = 0; pass < 2; ++pass) {
        psimp__cloud_seed *src = pass ? tmp : seeds, *dst = pass ? seeds : tmp;
        size_t sum = 0;
        memset(cnt, 0, 65536 * sizeof(size_t));
        for (i = 0; i < n; ++i) {
            uint32_t b;
            memcpy(&b, &src[i].score, sizeof b);
            cnt[(b >> (16 * pass)) & 0xFFFFu]++;
        }
        for (i = 0; i < 65536; ++i) { size_t c = cnt[i]; cnt[i] = sum; sum += c; }
        for (i = 0; i < n; ++i) {
            uint32_t b;
            memcpy(&b, &src[i].score, sizeof b);
            dst[cnt[(b >> (16 * pass)) & 0xFFFFu]++] = src[i];
        }
    }
    psimp__free(ctx, tmp, n * sizeof *tmp);
    psimp__free(ctx, cnt, 65536 * sizeof(size_t));
    return PSIMP_OK;
}

/* Grows one region from `seed` with label `label`; members end in queue[0, size). */
static size_t psimp__cloud_grow(psimp__cloud_run *R, size_t seed, int32_t label, double *nrm, double *cen)
{
    const double *P = R->grid.points;
    size_t k = R->k, head = 0, tail = 0, next_fit = 2 * (k + 1), pass, j, before;
    psimp__cloud_acc acc;
    double hint[3], w[3], eps = R->eps;
    hint[0] = R->normal[3 * seed]; hint[1] = R->normal[3 * seed + 1]; hint[2] = R->normal[3 * seed + 2];
    /* initial plane: the seed's neighbourhood */
    psimp__cloud_acc_init(&acc, P + 3 * seed);
    psimp__cloud_acc_add(&acc, P + 3 * seed);
    for (j = 0; j < k && R->nbr[seed * k + j] != PSIMP_NONE; ++j)
        psimp__cloud_acc_add(&acc, P + 3 * (size_t)R->nbr[seed * k + j]);
    psimp__cloud_acc_fit(&acc, hint, nrm, cen, NULL);
    if (R->use_file_normals) { nrm[0] = hint[0]; nrm[1] = hint[1]; nrm[2] = hint[2]; }
    psimp__cloud_acc_init(&acc, P + 3 * seed);
    R->lab[seed] = label;
    R->queue[tail++] = (psimp_index)seed;
    psimp__cloud_acc_add(&acc, P + 3 * seed);
    for (pass = 0; pass < 3; ++pass) {
        before = tail;
        head = 0;
        while (head < tail) {
            size_t i = R->queue[head++];
            for (j = 0; j < k; ++j) {
                psimp_index q = R->nbr[i * k + j];
                const double *p;
                const float *qn;
                double dist, dot;
                if (q == PSIMP_NONE) break;
                if (R->lab[q] != -1) continue;
                p = P + 3 * (size_t)q;
                dist = nrm[0] * (p[0] - cen[0]) + nrm[1] * (p[1] - cen[1]) + nrm[2] * (p[2] - cen[2]);
                if (fabs(dist) > eps) continue;
                qn = R->normal + 3 * (size_t)q;
                dot = nrm[0] * (double)qn[0] + nrm[1] * (double)qn[1] + nrm[2] * (double)qn[2];
                if (fabs(dot) < R->cos_th) continue;
                R->lab[q] = label;
                R->queue[tail++] = q;
                psimp__cloud_acc_add(&acc, p);
            }
            if (tail >= next_fit) {
                psimp__cloud_acc_fit(&acc, nrm, nrm, cen, w);
                next_fit = 2 * tail;
                /* a surface noisier than the median (a rough facade) may use 3 x its own RMS,
                 * up to twice the threshold, once it is large enough for its RMS to mean it */
                if (tail >= 8 * (k + 1) && 3.0 * sqrt(w[0] > 0.0 ? w[0] : 0.0) > eps)
                    eps = 3.0 * sqrt(w[0]) < 2.0 * R->eps ? 3.0 * sqrt(w[0]) : 2.0 * R->eps;
            }
        }
        if (tail >= 3) psimp__cloud_acc_fit(&acc, nrm, nrm, cen, NULL);
        if (pass > 0 && tail == before) break;
    }
    return tail;
}

/* Fills D from a unit normal and a centroid (grid frame): world plane, orientation, kind. */
static void psimp__cloud_set_plane(const psimp__cloud_run *R, psimp_detected_plane *D, const double *nrm,
                                   const double *cen, size_t count, double rms)
{
    const psimp_plane_options *o = R->opt;
    double n0 = nrm[0], n1 = nrm[1], n2 = nrm[2], hz, vt;
    hz = o->horizontal_angle > 0.0 ? o->horizontal_angle : 5.0;
    vt = o->vertical_angle > 0.0 ? o->vertical_angle : 10.0;
    if (R->orient_up && n2 < 0.0) { n0 = -n0; n1 = -n1; n2 = -n2; }
    memset(D, 0, sizeof *D);
    D->centroid[0] = cen[0] + R->grid.centre[0];
    D->centroid[1] = cen[1] + R->grid.centre[1];
    D->centroid[2] = cen[2] + R->grid.centre[2];
    D->plane.nx = n0; D->plane.ny = n1; D->plane.nz = n2;
    D->plane.d = -(n0 * D->centroid[0] + n1 * D->centroid[1] + n2 * D->centroid[2]);
    D->inlier_count = count;
    D->rms = rms;
    if (fabs(n2) >= cos(hz * PSIMP__CLOUD_PI / 180.0)) D->kind = PSIMP_PLANE_HORIZONTAL;
    else if (fabs(n2) <= sin(vt * PSIMP__CLOUD_PI / 180.0)) D->kind = PSIMP_PLANE_VERTICAL;
    else D->kind = PSIMP_PLANE_SLOPED;
}

/* Records region `label` (members queue[0, size)) as a plane in world coordinates. */
static psimp_result psimp__cloud_commit(psimp__cloud_run *R, size_t size, const double *nrm, const double *cen)
{
    double s2 = 0.0;
    size_t i;
    psimp_result r = PSIMP__GROW(R->ctx, R->planes, R->plane_cap, R->plane_count + 1);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < size; ++i) {
        const double *p = R->grid.points + 3 * (size_t)R->queue[i];
        double d = nrm[0] * (p[0] - cen[0]) + nrm[1] * (p[1] - cen[1]) + nrm[2] * (p[2] - cen[2]);
        s2 += d * d;
    }
    psimp__cloud_set_plane(R, &R->planes[R->plane_count++], nrm, cen, size, sqrt(s2 / (double)size));
    return PSIMP_OK;
}

/* Seeds in order of planarity, then growth; regions below min_size give their points back. */
static psimp_result psimp__cloud_regions(psimp__cloud_run *R)
{
    size_t n = R->n, i;
    psimp__cloud_seed *seeds = PSIMP__CAST(psimp__cloud_seed *, psimp__alloc_array(R->ctx, n, sizeof(psimp__cloud_seed)));
    psimp_result r = PSIMP_OK;
    if (!seeds) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < n; ++i) {
        float sc = R->score[i];
        seeds[i].score = sc > 0.0f ? sc : 0.0f; /* also maps -0 to +0 for the radix sort */
        seeds[i].pos = (psimp_index)i;
        R->lab[i] = -1;
    }
    r = psimp__cloud_sort_seeds(R->ctx, seeds, n);
    for (i = 0; r == PSIMP_OK && i < n; ++i) {
        size_t s = seeds[i].pos, size, j;
        double nrm[3], cen[3];
        if ((i & 65535u) == 0 && psimp__cloud_progress(R->opt, "planes", (double)i / (double)n)) {
            r = PSIMP_ERR_CANCELLED;
            break;
        }
        if (R->lab[s] != -1) continue;
        if (R->plane_count >= (size_t)INT32_MAX) break;
        size = psimp__cloud_grow(R, s, (int32_t)R->plane_count, nrm, cen);
        if (size < R->min_size) {
            for (j = 0; j < size; ++j) R->lab[R->queue[j]] = -1;
            continue;
        }
        r = psimp__cloud_commit(R, size, nrm, cen);
    }
    psimp__free(R->ctx, seeds, n * sizeof(psimp__cloud_seed));
    return r;
}

static int psimp__cloud_cmp_u64(const void *a, const void *b, void *ctx)
{
    uint64_t x = *PSIMP__CAST(const uint64_t *, a), y = *PSIMP__CAST(const uint64_t *, b);
    (void)ctx;
    return x < y ? -1 : x > y ? 1 : 0;
}

/* Contacts between regions, sorted (a pair appears once per point that links it): a point of a
 * region with a kNN neighbour in another, or an unassigned point with neighbours in both. */
static psimp_result psimp__cloud_contacts(psimp__cloud_run *R, uint64_t **out_keys, size_t *out_cap, size_t *out_n)
{
    uint64_t *keys = NULL, local[PSIMP__CLOUD_KMAX];
    size_t cap = 0, nk = 0, i, j, m, nl;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < R->n && r == PSIMP_OK; ++i) {
        int32_t a = R->lab[i], seen[PSIMP__CLOUD_KMAX + 1];
        size_t ns = 0, x, y;
        if (a >= 0) seen[ns++] = a;
        for (j = 0; j < R->k; ++j) {
            psimp_index q = R->nbr[i * R->k + j];
            int32_t b;
            if (q == PSIMP_NONE) break;
            b = R->lab[q];
            if (b < 0) continue;
            for (m = 0; m < ns && seen[m] != b; ++m) {}
            if (m == ns) seen[ns++] = b;
        }
        nl = 0;
        for (x = 0; x < ns; ++x)
            for (y = x + 1; y < ns; ++y) {
                int32_t p = seen[x], q = seen[y];
                if (a >= 0 && x != 0) continue; /* an assigned point links its own region only */
                if (nl < PSIMP__CLOUD_KMAX)
                    local[nl++] = p < q ? ((uint64_t)(uint32_t)p << 32) | (uint32_t)q : ((uint64_t)(uint32_t)q << 32) | (uint32_t)p;
            }
        if (!nl) continue;
        r = PSIMP__GROW(R->ctx, keys, cap, nk + nl);
        if (r == PSIMP_OK) for (m = 0; m < nl; ++m) keys[nk++] = local[m];
    }
    if (r == PSIMP_OK) r = psimp__sort(R->ctx, keys, nk, sizeof(uint64_t), psimp__cloud_cmp_u64, NULL);
    if (r != PSIMP_OK) { psimp__free(R->ctx, keys, cap * sizeof(uint64_t)); keys = NULL; cap = nk = 0; }
    *out_keys = keys; *out_cap = cap; *out_n = nk;
    return r;
}

/* Region pairs (i < j) with at least min_adjacency contacts. */
static psimp_result psimp__cloud_adjacency(psimp__cloud_run *R, psimp_planes *out)
{
    uint64_t *keys;
    size_t cap, nk, i, j, runs = 0;
    psimp_result r = psimp__cloud_contacts(R, &keys, &cap, &nk);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < nk; i = j) {
        for (j = i; j < nk && keys[j] == keys[i]; ++j) {}
        if (j - i >= R->min_adj) keys[runs++] = keys[i];
    }
    if (runs) {
        out->adjacency = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, runs, 2 * sizeof(psimp_index)));
        if (!out->adjacency) r = PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (r == PSIMP_OK) {
        for (i = 0; i < runs; ++i) {
            out->adjacency[2 * i] = (psimp_index)(keys[i] >> 32);
            out->adjacency[2 * i + 1] = (psimp_index)(keys[i] & 0xFFFFFFFFu);
        }
        out->adjacency_count = runs;
    }
    psimp__free(R->ctx, keys, cap * sizeof(uint64_t));
    return r;
}

/* ---- merging of coplanar neighbours ---- */

typedef struct psimp__cloud_pair { uint64_t key; size_t count; } psimp__cloud_pair;
static int psimp__cloud_cmp_pair(const void *a, const void *b, void *ctx)
{
    const psimp__cloud_pair *x = PSIMP__CAST(const psimp__cloud_pair *, a), *y = PSIMP__CAST(const psimp__cloud_pair *, b);
    (void)ctx;
    if (x->count != y->count) return x->count > y->count ? -1 : 1;
    return x->key < y->key ? -1 : x->key > y->key ? 1 : 0;
}
static psimp_index psimp__cloud_find(psimp_index *parent, psimp_index a)
{
    while (parent[a] != a) { parent[a] = parent[parent[a]]; a = parent[a]; }
    return a;
}
static void psimp__cloud_acc_merge(psimp__cloud_acc *d, const psimp__cloud_acc *s)
{
    int i;
    d->n += s->n;
    for (i = 0; i < 3; ++i) d->s[i] += s->s[i];
    for (i = 0; i < 6; ++i) d->ss[i] += s->ss[i];
}

/* Greedy merging over adjacent pairs, most contacts first: two regions merge when their
 * normals are within merge_angle and their union's RMS distance to its own plane is at most
 * max(eps / 2, 1.2 x the RMS of the noisier part), at most eps: a fragmented noisy facade becomes one plane,
 * a fold of a few degrees does not. Merged planes are refitted; the others are kept as they are. */
static psimp_result psimp__cloud_merge(psimp__cloud_run *R)
{
    size_t np = R->plane_count, nk = 0, cap = 0, i, j, npairs = 0, nnew = 0;
    uint64_t *keys = NULL;
    psimp__cloud_pair *pairs = NULL;
    psimp_index *parent = NULL, *newidx = NULL;
    psimp__cloud_acc *acc = NULL;
    unsigned char *merged = NULL;
    double zero[3] = {0.0, 0.0, 0.0}, ang = R->opt->merge_angle > 0.0 ? R->opt->merge_angle : 10.0, cm;
    psimp_result r;
    if (np < 2 || R->opt->no_merge) return PSIMP_OK;
    cm = cos(ang * PSIMP__CLOUD_PI / 180.0);
    r = psimp__cloud_contacts(R, &keys, &cap, &nk);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < nk; i = j, ++npairs) for (j = i; j < nk && keys[j] == keys[i]; ++j) {}
    pairs = PSIMP__CAST(psimp__cloud_pair *, psimp__alloc_array(R->ctx, npairs ? npairs : 1, sizeof *pairs));
    parent = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, np, sizeof *parent));
    newidx = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, np, sizeof *newidx));
    acc = PSIMP__CAST(psimp__cloud_acc *, psimp__alloc_array(R->ctx, np, sizeof *acc));
    merged = PSIMP__CAST(unsigned char *, psimp__calloc_array(R->ctx, np, 1));
    if (!pairs || !parent || !newidx || !acc || !merged) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (npairs = 0, i = 0; i < nk; i = j, ++npairs) {
        for (j = i; j < nk && keys[j] == keys[i]; ++j) {}
        pairs[npairs].key = keys[i];
        pairs[npairs].count = j - i;
    }
    r = psimp__sort(R->ctx, pairs, npairs, sizeof *pairs, psimp__cloud_cmp_pair, NULL);
    if (r != PSIMP_OK) goto done;
    for (i = 0; i < np; ++i) { parent[i] = (psimp_index)i; psimp__cloud_acc_init(&acc[i], zero); }
    for (i = 0; i < R->n; ++i) if (R->lab[i] >= 0) psimp__cloud_acc_add(&acc[R->lab[i]], R->grid.points + 3 * i);
    for (i = 0; i < npairs; ++i) {
        psimp_index a = psimp__cloud_find(parent, (psimp_index)(pairs[i].key >> 32));
        psimp_index b = psimp__cloud_find(parent, (psimp_index)(pairs[i].key & 0xFFFFFFFFu));
        psimp__cloud_acc u;
        double na[3], nb[3], nu[3], cen[3], w[3], ra, lim;
        if (pairs[i].count < R->min_adj || a == b) continue;
        psimp__cloud_acc_fit(&acc[a], NULL, na, cen, NULL);
        psimp__cloud_acc_fit(&acc[b], NULL, nb, cen, NULL);
        if (fabs(na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]) < cm) continue;
        psimp__cloud_acc_fit(&acc[a], NULL, na, cen, w);
        ra = w[0];
        psimp__cloud_acc_fit(&acc[b], NULL, nb, cen, w);
        if (w[0] > ra) ra = w[0];
        u = acc[a];
        psimp__cloud_acc_merge(&u, &acc[b]);
        psimp__cloud_acc_fit(&u, na, nu, cen, w);
        /* the union must fit as well as its noisier part (1.2 x its RMS), or within eps / 2 */
        lim = 0.5 * R->eps;
        if (1.2 * sqrt(ra > 0.0 ? ra : 0.0) > lim) lim = 1.2 * sqrt(ra > 0.0 ? ra : 0.0);
        if (lim > R->eps) lim = R->eps; /* no drift through chains of merges */
        if (!(sqrt(w[0] > 0.0 ? w[0] : 0.0) <= lim)) continue;
        if (b < a) { psimp_index t = a; a = b; b = t; }
        parent[b] = a;
        acc[a] = u;
        merged[a] = 1;
    }
    for (i = 0; i < np; ++i) if (psimp__cloud_find(parent, (psimp_index)i) == (psimp_index)i) newidx[i] = (psimp_index)nnew++;
    for (i = 0; i < R->n; ++i) if (R->lab[i] >= 0) R->lab[i] = (int32_t)newidx[psimp__cloud_find(parent, (psimp_index)R->lab[i])];
    for (i = 0; i < np; ++i) {
        psimp_detected_plane *D;
        double n3[3], cen[3], w[3], hint[3];
        if (parent[i] != (psimp_index)i) continue;
        D = &R->planes[newidx[i]];
        if (newidx[i] != (psimp_index)i) *D = R->planes[i];
        if (!merged[i]) continue;
        hint[0] = D->plane.nx; hint[1] = D->plane.ny; hint[2] = D->plane.nz;
        psimp__cloud_acc_fit(&acc[i], hint, n3, cen, w);
        psimp__cloud_set_plane(R, D, n3, cen, (size_t)acc[i].n, sqrt(w[0] > 0.0 ? w[0] : 0.0));
    }
    R->plane_count = nnew;
done:
    psimp__free(R->ctx, keys, cap * sizeof(uint64_t));
    psimp__free(R->ctx, pairs, (npairs ? npairs : 1) * sizeof *pairs);
    psimp__free(R->ctx, parent, np * sizeof *parent);
    psimp__free(R->ctx, newidx, np * sizeof *newidx);
    psimp__free(R->ctx, acc, np * sizeof *acc);
    psimp__free(R->ctx, merged, np);
    return r;
}

PSIMP_API psimp_plane_options psimp_plane_options_default(void)
{
    psimp_plane_options o;
    memset(&o, 0, sizeof o);
    o.normals = PSIMP_NORMALS_AUTO;
    o.orientation = PSIMP_ORIENT_UP;
    return o;
}

PSIMP_API void psimp_planes_free(psimp_planes *p)
{
    if (!p) return;
    psimp__free(p->alloc_ctx, p->planes, p->plane_count * sizeof(psimp_detected_plane));
    psimp__free(p->alloc_ctx, p->labels, p->point_count * sizeof(int32_t));
    psimp__free(p->alloc_ctx, p->adjacency, p->adjacency_count * 2 * sizeof(psimp_index));
    p->planes = NULL; p->labels = NULL; p->adjacency = NULL;
    p->plane_count = p->point_count = p->adjacency_count = 0;
}

static void psimp__cloud_run_free(psimp__cloud_run *R)
{
    size_t n = R->n;
    psimp__free(R->ctx, R->nbr, n * R->k * sizeof(psimp_index));
    psimp__free(R->ctx, R->normal, n * 3 * sizeof(float));
    psimp__free(R->ctx, R->score, n * sizeof(float));
    psimp__free(R->ctx, R->lab, n * sizeof(int32_t));
    psimp__free(R->ctx, R->queue, n * sizeof(psimp_index));
    psimp__free(R->ctx, R->samples, R->nsamples * 2 * sizeof(double));
    psimp__free(R->ctx, R->planes, R->plane_cap * sizeof(psimp_detected_plane));
    psimp__cloud_grid_free(&R->grid);
}

/* Allocation of the work arrays and the output labels. */
static psimp_result psimp__cloud_alloc(psimp__cloud_run *R, psimp_planes *out)
{
    size_t n = R->n, nk;
    if (!psimp__size_mul(n, R->k, &nk) || !psimp__size_mul(nk, sizeof(psimp_index), &nk)) return PSIMP_ERR_TOO_LARGE;
    R->nbr = PSIMP__CAST(psimp_index *, psimp__alloc(R->ctx, nk));
    R->normal = PSIMP__CAST(float *, psimp__alloc_array(R->ctx, n, 3 * sizeof(float)));
    R->score = PSIMP__CAST(float *, psimp__alloc_array(R->ctx, n, sizeof(float)));
    R->lab = PSIMP__CAST(int32_t *, psimp__alloc_array(R->ctx, n, sizeof(int32_t)));
    R->queue = PSIMP__CAST(psimp_index *, psimp__alloc_array(R->ctx, n, sizeof(psimp_index)));
    R->nsamples = n < 65536 ? n : 65536;
    R->stride = n / R->nsamples;
    R->samples = PSIMP__CAST(double *, psimp__alloc_array(R->ctx, R->nsamples, 2 * sizeof(double)));
    out->labels = PSIMP__CAST(int32_t *, psimp__alloc_array(R->ctx, n, sizeof(int32_t)));
    if (out->labels) out->point_count = n;
    if (!R->nbr || !R->normal || !R->score || !R->lab || !R->queue || !R->samples || !out->labels)
        return PSIMP_ERR_OUT_OF_MEMORY;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_pointcloud_estimate_normals(const psimp_pointcloud *cloud, int k, int orientation,
                                                         void *alloc_ctx, double *out_normals,
                                                         double *out_planarity)
{
    psimp_plane_options o = psimp_plane_options_default();
    psimp_planes dummy;
    psimp__cloud_run R;
    psimp_result r;
    size_t i, nsamples_alloc;
    if (!cloud || !out_normals || (cloud->count && !cloud->xyz) || k < 0) return PSIMP_ERR_INVALID_ARGUMENT;
    if (cloud->count == 0) return PSIMP_OK;
    if (cloud->count >= (size_t)PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
    for (i = 0; i < 3 * cloud->count; ++i) if (!psimp__isfinite(cloud->xyz[i])) return PSIMP_ERR_NONFINITE;
    o.alloc_ctx = alloc_ctx;
    memset(&R, 0, sizeof R);
    memset(&dummy, 0, sizeof dummy);
    R.cloud = cloud; R.opt = &o; R.ctx = alloc_ctx; R.n = cloud->count;
    R.k = k ? (size_t)k : 10;
    if (R.k < 3) R.k = 3;
    if (R.k > PSIMP__CLOUD_KMAX) R.k = PSIMP__CLOUD_KMAX;
    R.orient_up = orientation == PSIMP_ORIENT_UP;
    R.grid.ctx = alloc_ctx;
    r = psimp__cloud_grid_build(&R.grid, cloud->xyz, R.n, R.k + 1);
    if (r == PSIMP_OK) r = psimp__cloud_alloc(&R, &dummy);
    nsamples_alloc = R.nsamples;
    if (r == PSIMP_OK) r = psimp__cloud_neighbours(&R);
    if (r == PSIMP_OK)
        for (i = 0; i < R.n; ++i) {
            size_t j = R.grid.order[i];
            out_normals[3 * j] = (double)R.normal[3 * i];
            out_normals[3 * j + 1] = (double)R.normal[3 * i + 1];
            out_normals[3 * j + 2] = (double)R.normal[3 * i + 2];
            if (out_planarity) out_planarity[j] = (double)R.score[i];
        }
    R.nsamples = nsamples_alloc;
    psimp__cloud_run_free(&R);
    psimp_planes_free(&dummy);
    return r;
}

PSIMP_API psimp_result psimp_planes_detect(const psimp_pointcloud *cloud, const psimp_plane_options *opt,
                                           psimp_planes *out)
{
    psimp_plane_options defaults = psimp_plane_options_default();
    psimp__cloud_run R;
    psimp_result r = PSIMP_OK;
    size_t i, nsamples_alloc;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    if (!opt) opt = &defaults;
    out->alloc_ctx = opt->alloc_ctx;
    if (!cloud || (cloud->count && !cloud->xyz) || opt->distance_threshold < 0.0 || opt->noise < 0.0 ||
        opt->spacing < 0.0 || opt->normal_threshold < 0.0 || opt->k < 0)
        return PSIMP_ERR_INVALID_ARGUMENT;
    memset(&R, 0, sizeof R);
    R.cloud = cloud; R.opt = opt; R.ctx = opt->alloc_ctx; R.n = cloud->count;
    R.k = opt->k ? (size_t)opt->k : 10;
    if (R.k < 3) R.k = 3;
    if (R.k > PSIMP__CLOUD_KMAX) R.k = PSIMP__CLOUD_KMAX;
    R.min_size = opt->min_region_size ? opt->min_region_size : (R.k > 10 ? R.k : 10);
    if (R.min_size < 3) R.min_size = 3;
    R.min_adj = opt->min_adjacency ? opt->min_adjacency : 2;
    R.use_file_normals = opt->normals == PSIMP_NORMALS_AUTO && cloud->normals != NULL;
    R.orient_up = opt->orientation == PSIMP_ORIENT_UP;
    if (R.n == 0) return PSIMP_OK;
    if (R.n >= (size_t)PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
    for (i = 0; i < 3 * R.n; ++i) if (!psimp__isfinite(cloud->xyz[i])) return PSIMP_ERR_NONFINITE;
    R.grid.ctx = R.ctx;
    r = psimp__cloud_grid_build(&R.grid, cloud->xyz, R.n, R.k + 1);
    if (r == PSIMP_OK) r = psimp__cloud_alloc(&R, out);
    nsamples_alloc = R.nsamples;
    if (r == PSIMP_OK) r = psimp__cloud_neighbours(&R);
    if (r == PSIMP_OK) r = psimp__cloud_scales(&R);
    if (r == PSIMP_OK) r = psimp__cloud_regions(&R);
    if (r == PSIMP_OK) r = psimp__cloud_merge(&R);
    if (r == PSIMP_OK) r = psimp__cloud_adjacency(&R, out);
    if (r == PSIMP_OK && psimp__cloud_progress(opt, "planes", 1.0)) r = PSIMP_ERR_CANCELLED;
    if (r == PSIMP_OK && R.plane_cap > R.plane_count) { /* exact size, so the free size is right */
        void *p = psimp__realloc(R.ctx, R.planes, R.plane_cap * sizeof(psimp_detected_plane),
                                 R.plane_count * sizeof(psimp_detected_plane));
        if (p) { R.planes = PSIMP__CAST(psimp_detected_plane *, p); R.plane_cap = R.plane_count; }
        else r = PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (r == PSIMP_OK) {
        for (i = 0; i < R.n; ++i) out->labels[R.grid.order[i]] = R.lab[i];
        out->planes = R.planes;
        out->plane_count = R.plane_count;
        R.planes = NULL; R.plane_cap = 0;
        out->spacing = R.spacing; out->noise = R.noise; out->distance_threshold = R.eps;
    }
    R.nsamples = nsamples_alloc;
    psimp__cloud_run_free(&R);
    if (r != PSIMP_OK) {
        psimp_planes_free(out);
        memset(out, 0, sizeof *out);
        out->alloc_ctx = opt->alloc_ctx;
    }
    return r;
}
