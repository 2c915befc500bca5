/* tests/test_exact.c - exact predicates (>>exact) against exact integer arithmetic: small
 * integers (64-bit) and near-degenerate doubles (128-bit integers) where plain double evaluation
 * gets the sign wrong. */
#include "test.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"

__extension__ typedef __int128 i128;

static psimp_vec2 v2(double x, double y)
{
    psimp_vec2 v;
    v.x = x; v.y = y;
    return v;
}
static int sgn64(long long x) { return (x > 0) - (x < 0); }
static int sgn128(i128 x) { return (x > 0) - (x < 0); }
static double ri(int lo, int hi) { return (double)(int)test_range(lo, hi + 1); }

static void test_snap(void)
{
    int i;
    test_seed(3);
    for (i = 0; i < 10000; ++i) {
        double x = test_range(-2, 2), s = psimp_exact_snap(x), k = s / PSIMP_EXACT_GRID;
        CHECK(fabs(s - x) <= 0.5 * PSIMP_EXACT_GRID);
        CHECK(k == floor(k));
    }
    CHECK(psimp_exact_snap(0.25) == 0.25 && psimp_exact_snap(-1.0) == -1.0);
}

static void test_orient_small(void)
{
    int i;
    test_seed(11);
    for (i = 0; i < 200000; ++i) {
        long long px = (long long)ri(-8, 8), py = (long long)ri(-8, 8), qx = (long long)ri(-8, 8), qy = (long long)ri(-8, 8);
        long long rx = (long long)ri(-8, 8), ry = (long long)ri(-8, 8);
        int want = sgn64((qx - px) * (ry - py) - (qy - py) * (rx - px));
        int got = psimp_orient2d(v2((double)px, (double)py), v2((double)qx, (double)qy), v2((double)rx, (double)ry));
        CHECKM(got == want, "orient2d small case %d", i);
        if (got != want) break;
    }
}

/* Kettner et al.'s classroom example: p near (0.5, 0.5) on a 256 x 256 grid of ulps, q = (12, 12),
 * r = (24, 24). The exact sign is sign(py - px); naive evaluation gets many of them wrong. */
static void test_orient_near_degenerate(void)
{
    int x, y, naive_wrong = 0;
    const double u = ldexp(1.0, -53);
    psimp_vec2 q = v2(12, 12), r = v2(24, 24);
    for (y = 0; y < 256; ++y)
        for (x = 0; x < 256; ++x) {
            psimp_vec2 p = v2(0.5 + x * u, 0.5 + y * u);
            int want = (p.y > p.x) - (p.y < p.x);
            double naive = (q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x);
            int ns = (naive > 0) - (naive < 0);
            naive_wrong += ns != want;
            CHECKM(psimp_orient2d(p, q, r) == want, "orient2d near-degenerate x=%d y=%d", x, y);
            CHECK(psimp_orient2d(q, r, p) == want && psimp_orient2d(r, q, p) == -want);
        }
    CHECKM(naive_wrong > 1000, "the naive evaluation should fail often here (it failed %d times)", naive_wrong);
}

static void test_cross_sign(void)
{
    int i, naive_wrong = 0;
    test_seed(12);
    for (i = 0; i < 100000; ++i) {
        /* u = (a, a + e), v = (a - 1, a + e - 1): cross = e, products about 2^102 (integers below 2^51
         * are exact doubles; their products are exact in 128 bits but not in doubles) */
        long long a = (long long)test_range(1125899906842624.0, 2251799813685248.0), e = (long long)test_range(-2, 3);
        long long b = a + e, c = a - 1, d = a + e - 1;
        if (i & 1) { a = -a; c = -c; }
        i128 want = (i128)a * d - (i128)b * c;
        double naive = (double)a * (double)d - (double)b * (double)c;
        int got = psimp_exact_cross_sign(v2((double)a, (double)b), v2((double)c, (double)d));
        naive_wrong += ((naive > 0) - (naive < 0)) != sgn128(want);
        CHECKM(got == sgn128(want), "cross sign case %d", i);
        if (got != sgn128(want)) break;
    }
    CHECK(naive_wrong > 100);
}

static void test_angle_compare(void)
{
    int i;
    test_seed(13);
    for (i = 0; i < 100000; ++i) {
        psimp_vec2 u = v2(ri(-6, 6), ri(-6, 6)), v = v2(ri(-6, 6), ri(-6, 6));
        double au, av;
        int want;
        if ((u.x == 0 && u.y == 0) || (v.x == 0 && v.y == 0)) continue;
        au = atan2(u.y, u.x); av = atan2(v.y, v.x);
        if (au < 0) au += 6.283185307179586;
        if (av < 0) av += 6.283185307179586;
        /* same direction exactly when the cross product is 0 and the dot product positive */
        if (u.x * v.y - u.y * v.x == 0 && u.x * v.x + u.y * v.y > 0) want = 0;
        else want = au < av ? -1 : 1;
        CHECKM(psimp_exact_angle_compare(u, v) == want, "angle (%g %g) (%g %g)", u.x, u.y, v.x, v.y);
    }
    CHECK(psimp_exact_angle_compare(v2(1, 0), v2(-1, -1e-300)) == -1);
    CHECK(psimp_exact_angle_compare(v2(-1, 0), v2(-1, -1e-300)) == -1);
    CHECK(psimp_exact_angle_compare(v2(1, -1e-300), v2(1, 0)) == 1);
}

/* t(I1) - t(I2) for L = p + t d and Mi = ci + s mi, by integers. */
static int order_ref(const long long *v)
{
    long long px = v[0], py = v[1], dx = v[2], dy = v[3];
    long long n1 = (v[4] - px) * v[7] - (v[5] - py) * v[6], D1 = dx * v[7] - dy * v[6];
    long long n2 = (v[8] - px) * v[11] - (v[9] - py) * v[10], D2 = dx * v[11] - dy * v[10];
    if (D1 == 0 || D2 == 0) return 0;
    return sgn128((i128)n1 * D2 - (i128)n2 * D1) * sgn64(D1) * sgn64(D2);
}
static int order_got(const long long *v)
{
    return psimp_exact_line_order(v2((double)v[0], (double)v[1]), v2((double)v[2], (double)v[3]),
                                  v2((double)v[4], (double)v[5]), v2((double)v[6], (double)v[7]),
                                  v2((double)v[8], (double)v[9]), v2((double)v[10], (double)v[11]));
}
/* x, y with a x + b y = gcd(a, b), returns the gcd (|a|, |b| > 0). */
static long long egcd(long long a, long long b, long long *x, long long *y)
{
    long long x0 = 1, y0 = 0, x1 = 0, y1 = 1;
    while (b != 0) {
        long long q = a / b, t;
        t = a - q * b; a = b; b = t;
        t = x0 - q * x1; x0 = x1; x1 = t;
        t = y0 - q * y1; y0 = y1; y1 = t;
    }
    *x = x0; *y = y0;
    return a;
}
static void test_line_order(void)
{
    long long v[12];
    int i, j, zeros = 0, naive_wrong = 0;
    test_seed(14);
    for (i = 0; i < 200000; ++i) {
        for (j = 0; j < 12; ++j) v[j] = (long long)ri(-6, 6);
        CHECKM(order_got(v) == order_ref(v), "line order small case %d", i);
        zeros += order_ref(v) == 0;
    }
    CHECK(zeros > 100);
    /* near-degenerate: M1 and M2 meet L at almost the same point, coordinates about 2^27 (the
     * snapped grid has 2^40 steps; products overflow doubles but not 128-bit integers) */
    for (i = 0; i < 100000; ++i) {
        long long B = 1LL << 27, t = (long long)test_range(-64, 64);
        double n1, n2, D1, D2, naive;
        v[0] = (long long)test_range(-B, B); v[1] = (long long)test_range(-B, B);
        v[2] = (long long)test_range(-B, B); v[3] = (long long)test_range(-B, B);
        /* common point X = p + t d, M1 through X, M2 through X moved by a unit */
        v[6] = (long long)test_range(-B, B); v[7] = (long long)test_range(-B, B);
        v[4] = v[0] + t * v[2] - 3 * v[6]; v[5] = v[1] + t * v[3] - 3 * v[7];
        /* M2 through X moved by o with cross(o, m2) = s in {-1, 0, 1}: the smallest possible
         * separation along L, 1 / |D2|, far below one ulp of t */
        {
            long long ox, oy, g, sh = (long long)test_range(-1, 2);
            do {
                v[10] = (long long)test_range(-B, B); v[11] = (long long)test_range(-B, B);
                g = egcd(v[11], -v[10], &ox, &oy); /* ox m2y - oy m2x = g */
            } while (g != 1 && g != -1);
            ox *= g * sh; oy *= g * sh;
            v[8] = v[0] + t * v[2] + 5 * v[10] + ox;
            v[9] = v[1] + t * v[3] + 5 * v[11] + oy;
        }
        CHECKM(order_got(v) == order_ref(v), "line order near-degenerate case %d", i);
        if (order_got(v) != order_ref(v)) break;
        n1 = ((double)v[4] - (double)v[0]) * (double)v[7] - ((double)v[5] - (double)v[1]) * (double)v[6];
        n2 = ((double)v[8] - (double)v[0]) * (double)v[11] - ((double)v[9] - (double)v[1]) * (double)v[10];
        D1 = (double)v[2] * (double)v[7] - (double)v[3] * (double)v[6];
        D2 = (double)v[2] * (double)v[11] - (double)v[3] * (double)v[10];
        naive = (n1 / D1 - n2 / D2);
        naive_wrong += ((naive > 0) - (naive < 0)) != order_ref(v);
    }
    CHECKM(naive_wrong > 100, "naive line order wrong %d times", naive_wrong);
}

static void test_line_det(void)
{
    long long v[12];
    int i, j, zeros = 0;
    test_seed(15);
    for (i = 0; i < 100000; ++i) {
        long long a[3], b[3], c[3], det;
        for (j = 0; j < 12; ++j) v[j] = (long long)ri(-5, 5);
        if (i % 3 == 0) { /* force concurrency: all three through (v0, v1) */
            v[4] = v[0]; v[5] = v[1]; v[8] = v[0]; v[9] = v[1];
        }
        for (j = 0; j < 3; ++j) {
            long long px = v[4 * j], py = v[4 * j + 1], qx = v[4 * j + 2], qy = v[4 * j + 3];
            a[j] = py - qy; b[j] = qx - px; c[j] = px * qy - py * qx;
        }
        det = a[0] * (b[1] * c[2] - b[2] * c[1]) - b[0] * (a[1] * c[2] - a[2] * c[1]) + c[0] * (a[1] * b[2] - a[2] * b[1]);
        zeros += det == 0;
        CHECKM(psimp_exact_line_det_sign(v2((double)v[0], (double)v[1]), v2((double)v[2], (double)v[3]),
                                         v2((double)v[4], (double)v[5]), v2((double)v[6], (double)v[7]),
                                         v2((double)v[8], (double)v[9]), v2((double)v[10], (double)v[11])) == sgn64(det),
               "line det case %d", i);
    }
    CHECK(zeros > 30000);
    /* three lines through (0.25, 0.25) exactly, then one moved by 2^-45: the sign must flip */
    {
        const double u = ldexp(1.0, -45);
        int s0 = psimp_exact_line_det_sign(v2(0.125, 0.125), v2(0.375, 0.375), v2(0.125, 0.375), v2(0.375, 0.125),
                                           v2(0.25, 0.0), v2(0.25, 1.0));
        int s1 = psimp_exact_line_det_sign(v2(0.125, 0.125), v2(0.375, 0.375), v2(0.125, 0.375), v2(0.375, 0.125),
                                           v2(0.25 + u, 0.0), v2(0.25 + u, 1.0));
        int s2 = psimp_exact_line_det_sign(v2(0.125, 0.125), v2(0.375, 0.375), v2(0.125, 0.375), v2(0.375, 0.125),
                                           v2(0.25 - u, 0.0), v2(0.25 - u, 1.0));
        CHECK(s0 == 0 && s1 != 0 && s2 == -s1);
    }
}

int main(void)
{
    RUN(test_snap);
    RUN(test_orient_small);
    RUN(test_orient_near_degenerate);
    RUN(test_cross_sign);
    RUN(test_angle_compare);
    RUN(test_line_order);
    RUN(test_line_det);
    return TEST_END();
}
