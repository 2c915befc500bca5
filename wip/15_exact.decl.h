/* =========================================================================
 * >>exact   Exact orientation predicates (floating-point expansions)      [api]
 * =========================================================================
 * Signs of small polynomials in double inputs, always exact: a floating-point filter first, then
 * Shewchuk-style expansions (two_sum, two_product by Dekker's split, no FMA reliance; grow, scale
 * and sum with zero elimination). Overflow and underflow are out of scope (keep |x| < 1e100).
 * How the kinetic partition uses them: input coordinates are normalized (scene in the unit disk,
 * power-of-two scale) and snapped to the grid 2^-40 (psimp_exact_snap). Collinearity of input segments is then an
 * exact property of the snapped points, differences of coordinates are exact doubles, and every
 * combinatorial decision (order of intersection points along a line, side tests, angular order
 * around a vertex) is a sign computed by the functions below, so no two decisions contradict. */

/* The snapping grid of the kinetic partition: 2^-40 normalized units (about 1e-12 of R). */
#define PSIMP_EXACT_GRID (1.0 / 1099511627776.0)
/* x rounded to the nearest multiple of PSIMP_EXACT_GRID (ties up); exact for |x| < 2^12. */
PSIMP_API double psimp_exact_snap(double x);

/* Sign of det[q - p, r - p]: +1 when p, q, r turn counter-clockwise (r left of p->q), -1 when
 * clockwise, 0 when collinear. Exact for any finite doubles. */
PSIMP_API int psimp_orient2d(psimp_vec2 p, psimp_vec2 q, psimp_vec2 r);
/* Sign of the cross product u.x v.y - u.y v.x, exact. */
PSIMP_API int psimp_exact_cross_sign(psimp_vec2 u, psimp_vec2 v);
/* Compares directions u and v (both non-zero) by their angle in [0, 2 pi) from the +x axis:
 * -1 when u comes first, 0 when they point the same way, +1 otherwise. Exact. */
PSIMP_API int psimp_exact_angle_compare(psimp_vec2 u, psimp_vec2 v);
/* Order along the line L = {p + t d} of its intersections I1, I2 with the lines M1 = {c1 + s m1}
 * and M2 = {c2 + s m2}: the sign of t(I1) - t(I2) (-1: I1 comes first in direction d). Returns 0
 * when the points coincide or when M1 or M2 is parallel to L (no intersection). Exact: the sign of
 * cross(c1 - p, m1) cross(d, m2) - cross(c2 - p, m2) cross(d, m1) times the signs of the
 * denominators. An endpoint e of a segment on L is the cut by the perpendicular (e, (-d.y, d.x)). */
PSIMP_API int psimp_exact_line_order(psimp_vec2 p, psimp_vec2 d, psimp_vec2 c1, psimp_vec2 m1,
                                     psimp_vec2 c2, psimp_vec2 m2);
/* Sign of det(L1, L2, L3) for the lines Li through the points pi, qi (Li = (pi, 1) x (qi, 1)):
 * 0 exactly when the three lines meet in one point, possibly at infinity (paper eq. 5). */
PSIMP_API int psimp_exact_line_det_sign(psimp_vec2 p1, psimp_vec2 q1, psimp_vec2 p2, psimp_vec2 q2,
                                        psimp_vec2 p3, psimp_vec2 q3);
