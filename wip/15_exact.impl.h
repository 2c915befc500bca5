/* =========================================================================
 * >>exact   Exact orientation predicates (floating-point expansions)      [impl]
 * =========================================================================
 * Expansions are arrays of non-overlapping doubles, increasing magnitude, zeros eliminated; their
 * sign is the sign of the last component. Each predicate evaluates in plain doubles with a forward
 * error bound first and only falls back to expansions when the estimate is too close to zero.
 * Buffer sizes below are the worst-case component counts of each product. */

#define PSIMP__EXACT_EPS (1.1102230246251565e-16) /* 2^-53 */

static void psimp__exact_two_sum(double a, double b, double *x, double *y)
{
    double bv, av;
    *x = a + b;
    bv = *x - a;
    av = *x - bv;
    *y = (a - av) + (b - bv);
}
static void psimp__exact_split(double a, double *hi, double *lo)
{
    double c = 134217729.0 * a; /* 2^27 + 1 */
    double abig = c - a;
    *hi = c - abig;
    *lo = a - *hi;
}
static void psimp__exact_two_product(double a, double b, double *x, double *y)
{
    double ahi, alo, bhi, blo, e1, e2, e3;
    *x = a * b;
    psimp__exact_split(a, &ahi, &alo);
    psimp__exact_split(b, &bhi, &blo);
    e1 = *x - ahi * bhi;
    e2 = e1 - alo * bhi;
    e3 = e2 - ahi * blo;
    *y = alo * blo - e3;
}
/* h = e + b; returns the length of h (at most elen + 1). h may not alias e. */
static int psimp__exact_grow(int elen, const double *e, double b, double *h)
{
    double q = b, hh;
    int i, n = 0;
    for (i = 0; i < elen; ++i) {
        psimp__exact_two_sum(q, e[i], &q, &hh);
        if (hh != 0.0) h[n++] = hh;
    }
    if (q != 0.0 || n == 0) h[n++] = q;
    return n;
}
/* h = e + f by repeated growth (Shewchuk's expansion_sum); lengths are small here. h holds
 * elen + flen doubles; tmp the same. */
static int psimp__exact_sum(int elen, const double *e, int flen, const double *f, double *h, double *tmp)
{
    int i, n = elen;
    memcpy(h, e, (size_t)elen * sizeof(double));
    for (i = 0; i < flen; ++i) {
        n = psimp__exact_grow(n, h, f[i], tmp);
        memcpy(h, tmp, (size_t)n * sizeof(double));
    }
    return n;
}
/* h = e * b; h holds 2 elen doubles. */
static int psimp__exact_scale(int elen, const double *e, double b, double *h)
{
    double q, hh, p1, p0, s;
    int i, n = 0;
    if (elen == 0) { h[0] = 0.0; return 1; }
    psimp__exact_two_product(e[0], b, &q, &hh);
    if (hh != 0.0) h[n++] = hh;
    for (i = 1; i < elen; ++i) {
        psimp__exact_two_product(e[i], b, &p1, &p0);
        psimp__exact_two_sum(q, p0, &s, &hh);
        if (hh != 0.0) h[n++] = hh;
        psimp__exact_two_sum(p1, s, &q, &hh);
        if (hh != 0.0) h[n++] = hh;
    }
    if (q != 0.0 || n == 0) h[n++] = q;
    return n;
}
/* h = e * f; h holds 2 elen flen doubles (elen <= 32, result at most 256 here). */
static int psimp__exact_mul(int elen, const double *e, int flen, const double *f, double *h)
{
    double part[64], acc[256], tmp[256];
    int j, n = 1, m;
    acc[0] = 0.0;
    for (j = 0; j < flen; ++j) {
        m = psimp__exact_scale(elen, e, f[j], part);
        n = psimp__exact_sum(n, acc, m, part, h, tmp);
        memcpy(acc, h, (size_t)n * sizeof(double));
    }
    memcpy(h, acc, (size_t)n * sizeof(double));
    return n;
}
static int psimp__exact_negate(int n, double *e)
{
    int i;
    for (i = 0; i < n; ++i) e[i] = -e[i];
    return n;
}
static int psimp__exact_sign(int n, const double *e)
{
    double v = n > 0 ? e[n - 1] : 0.0;
    return v > 0.0 ? 1 : (v < 0.0 ? -1 : 0);
}
/* a - b as an expansion of at most two components. */
static int psimp__exact_diff(double a, double b, double *h)
{
    double x, y;
    psimp__exact_two_sum(a, -b, &x, &y);
    if (y != 0.0) { h[0] = y; h[1] = x; return 2; }
    h[0] = x;
    return 1;
}
/* a b - c d as an expansion (at most 4 components). */
static int psimp__exact_cross2(double a, double b, double c, double d, double *h)
{
    double p[2], q[2], tmp[4];
    psimp__exact_two_product(a, b, &p[1], &p[0]);
    psimp__exact_two_product(-c, d, &q[1], &q[0]);
    return psimp__exact_sum(2, p, 2, q, h, tmp);
}
/* ex my - ey mx with ex, ey expansions of at most 2 components (result at most 8). */
static int psimp__exact_cross_e(int exn, const double *ex, int eyn, const double *ey, double mx, double my,
                                double *h)
{
    double a[4], b[4], tmp[8];
    int an = psimp__exact_scale(exn, ex, my, a);
    int bn = psimp__exact_scale(eyn, ey, -mx, b);
    return psimp__exact_sum(an, a, bn, b, h, tmp);
}

PSIMP_API double psimp_exact_snap(double x)
{
    return floor(x * 1099511627776.0 + 0.5) * PSIMP_EXACT_GRID;
}

PSIMP_API int psimp_exact_cross_sign(psimp_vec2 u, psimp_vec2 v)
{
    double l = u.x * v.y, r = u.y * v.x, det = l - r, h[4];
    double bound = 3.0 * PSIMP__EXACT_EPS * (fabs(l) + fabs(r));
    if (det > bound) return 1;
    if (-det > bound) return -1;
    return psimp__exact_sign(psimp__exact_cross2(u.x, v.y, u.y, v.x, h), h);
}

PSIMP_API int psimp_orient2d(psimp_vec2 p, psimp_vec2 q, psimp_vec2 r)
{
    double l = (q.x - p.x) * (r.y - p.y), rr = (q.y - p.y) * (r.x - p.x), det = l - rr;
    double bound = (3.0 + 16.0 * PSIMP__EXACT_EPS) * PSIMP__EXACT_EPS * (fabs(l) + fabs(rr));
    double t[6][2], acc[12], h[12], tmp[12];
    int i, n;
    if (det > bound) return 1;
    if (-det > bound) return -1;
    /* det = px qy - px ry - py qx + py rx + qx ry - qy rx, six exact products */
    psimp__exact_two_product(p.x, q.y, &t[0][1], &t[0][0]);
    psimp__exact_two_product(-p.x, r.y, &t[1][1], &t[1][0]);
    psimp__exact_two_product(-p.y, q.x, &t[2][1], &t[2][0]);
    psimp__exact_two_product(p.y, r.x, &t[3][1], &t[3][0]);
    psimp__exact_two_product(q.x, r.y, &t[4][1], &t[4][0]);
    psimp__exact_two_product(-q.y, r.x, &t[5][1], &t[5][0]);
    acc[0] = t[0][0]; acc[1] = t[0][1]; n = 2;
    for (i = 1; i < 6; ++i) {
        n = psimp__exact_sum(n, acc, 2, t[i], h, tmp);
        memcpy(acc, h, (size_t)n * sizeof(double));
    }
    return psimp__exact_sign(n, acc);
}

PSIMP_API int psimp_exact_angle_compare(psimp_vec2 u, psimp_vec2 v)
{
    /* half 0: angle in [0, pi), half 1: [pi, 2 pi) */
    int hu = (u.y < 0.0 || (u.y == 0.0 && u.x < 0.0));
    int hv = (v.y < 0.0 || (v.y == 0.0 && v.x < 0.0));
    if (hu != hv) return hu < hv ? -1 : 1;
    return -psimp_exact_cross_sign(u, v); /* cross > 0: v is counter-clockwise of u, u first */
}

/* Exact sign of cross(d, m) and its expansion. */
static int psimp__exact_denominator(psimp_vec2 d, psimp_vec2 m, double *h, int *n)
{
    *n = psimp__exact_cross2(d.x, m.y, d.y, m.x, h);
    return psimp__exact_sign(*n, h);
}

PSIMP_API int psimp_exact_line_order(psimp_vec2 p, psimp_vec2 d, psimp_vec2 c1, psimp_vec2 m1,
                                     psimp_vec2 c2, psimp_vec2 m2)
{
    double ex1 = c1.x - p.x, ey1 = c1.y - p.y, ex2 = c2.x - p.x, ey2 = c2.y - p.y;
    double n1 = ex1 * m1.y - ey1 * m1.x, n2 = ex2 * m2.y - ey2 * m2.x;
    double D1 = d.x * m1.y - d.y * m1.x, D2 = d.x * m2.y - d.y * m2.x;
    double N1 = fabs(ex1 * m1.y) + fabs(ey1 * m1.x), N2 = fabs(ex2 * m2.y) + fabs(ey2 * m2.x);
    double A1 = fabs(d.x * m1.y) + fabs(d.y * m1.x), A2 = fabs(d.x * m2.y) + fabs(d.y * m2.x);
    double det = n1 * D2 - n2 * D1, bound = 16.0 * PSIMP__EXACT_EPS * (N1 * A2 + N2 * A1);
    double dd1[4], dd2[4], e1x[2], e1y[2], e2x[2], e2y[2], nn1[8], nn2[8], a[64], b[64], h[128], tmp[128];
    int s1, s2, dn1, dn2, k1x, k1y, k2x, k2y, nl1, nl2, an, bn, hn;
    s1 = D1 > 4.0 * PSIMP__EXACT_EPS * A1 ? 1 : (-D1 > 4.0 * PSIMP__EXACT_EPS * A1 ? -1 : 2);
    s2 = D2 > 4.0 * PSIMP__EXACT_EPS * A2 ? 1 : (-D2 > 4.0 * PSIMP__EXACT_EPS * A2 ? -1 : 2);
    if (s1 != 2 && s2 != 2) {
        if (det > bound) return s1 * s2;
        if (-det > bound) return -s1 * s2;
    }
    s1 = psimp__exact_denominator(d, m1, dd1, &dn1);
    s2 = psimp__exact_denominator(d, m2, dd2, &dn2);
    if (s1 == 0 || s2 == 0) return 0;
    k1x = psimp__exact_diff(c1.x, p.x, e1x); k1y = psimp__exact_diff(c1.y, p.y, e1y);
    k2x = psimp__exact_diff(c2.x, p.x, e2x); k2y = psimp__exact_diff(c2.y, p.y, e2y);
    nl1 = psimp__exact_cross_e(k1x, e1x, k1y, e1y, m1.x, m1.y, nn1);
    nl2 = psimp__exact_cross_e(k2x, e2x, k2y, e2y, m2.x, m2.y, nn2);
    an = psimp__exact_mul(nl1, nn1, dn2, dd2, a);
    bn = psimp__exact_negate(psimp__exact_mul(nl2, nn2, dn1, dd1, b), b);
    hn = psimp__exact_sum(an, a, bn, b, h, tmp);
    return psimp__exact_sign(hn, h) * s1 * s2;
}

/* The line (a, b, c) = (p, 1) x (q, 1) as expansions: a, b of 2 components, c of 4. */
static void psimp__exact_line_of(psimp_vec2 p, psimp_vec2 q, double *a, int *an, double *b, int *bn,
                                 double *c, int *cn)
{
    *an = psimp__exact_diff(p.y, q.y, a);
    *bn = psimp__exact_diff(q.x, p.x, b);
    *cn = psimp__exact_cross2(p.x, q.y, p.y, q.x, c);
}
/* e f - g h for expansions (sizes: e f and g h at most 64 each). */
static int psimp__exact_minor(int en, const double *e, int fn, const double *f, int gn, const double *g,
                              int hn, const double *h, double *out)
{
    double x[64], y[64], tmp[128];
    int xn = psimp__exact_mul(en, e, fn, f, x);
    int yn = psimp__exact_negate(psimp__exact_mul(gn, g, hn, h, y), y);
    return psimp__exact_sum(xn, x, yn, y, out, tmp);
}

PSIMP_API int psimp_exact_line_det_sign(psimp_vec2 p1, psimp_vec2 q1, psimp_vec2 p2, psimp_vec2 q2,
                                        psimp_vec2 p3, psimp_vec2 q3)
{
    double a1[2], b1[2], c1[4], a2[2], b2[2], c2[4], a3[2], b3[2], c3[4];
    double m1[32], m2[32], m3[32], t1[128], t2[128], t3[256], s[256], u[512], tmp[512];
    int a1n, b1n, c1n, a2n, b2n, c2n, a3n, b3n, c3n, m1n, m2n, m3n, t1n, t2n, t3n, sn, un;
    psimp__exact_line_of(p1, q1, a1, &a1n, b1, &b1n, c1, &c1n);
    psimp__exact_line_of(p2, q2, a2, &a2n, b2, &b2n, c2, &c2n);
    psimp__exact_line_of(p3, q3, a3, &a3n, b3, &b3n, c3, &c3n);
    /* det = a1 (b2 c3 - b3 c2) - b1 (a2 c3 - a3 c2) + c1 (a2 b3 - a3 b2) */
    m1n = psimp__exact_minor(b2n, b2, c3n, c3, b3n, b3, c2n, c2, m1);
    m2n = psimp__exact_minor(a2n, a2, c3n, c3, a3n, a3, c2n, c2, m2);
    m3n = psimp__exact_minor(a2n, a2, b3n, b3, a3n, a3, b2n, b2, m3);
    t1n = psimp__exact_mul(m1n, m1, a1n, a1, t1);
    t2n = psimp__exact_negate(psimp__exact_mul(m2n, m2, b1n, b1, t2), t2);
    t3n = psimp__exact_mul(m3n, m3, c1n, c1, t3);
    sn = psimp__exact_sum(t1n, t1, t2n, t2, s, tmp);
    un = psimp__exact_sum(sn, s, t3n, t3, u, tmp);
    return psimp__exact_sign(un, u);
}
