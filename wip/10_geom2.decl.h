/* =========================================================================
 * >>geom2   Homogeneous 2D lines and points (paper 6.1)                   [api]
 * =========================================================================
 * Lines (a, b, c) are kept in Euclidean normal form a^2 + b^2 = 1, so that a x + b y + c is the
 * signed distance of (x, y) to the line, dot2d(L1, L2) is the cosine of their angle and
 * det(Li, Lj, Lk) is the concurrency measure D_ijk of paper equation 5. */

/* The oriented line through p then q, normalized; {0,0,0} when p == q. */
PSIMP_API psimp_line2  psimp_line2_join(psimp_vec2 p, psimp_vec2 q);
/* The homogeneous intersection point L1 x L2 (w = sin of the angle for normalized lines). */
PSIMP_API psimp_point2 psimp_line2_meet(psimp_line2 l1, psimp_line2 l2);
/* Rescales (a, b, c) so that a^2 + b^2 = 1; returns {0,0,0} when a = b = 0. */
PSIMP_API psimp_line2  psimp_line2_normalize(psimp_line2 l);
/* det(Li, Lj, Lk) = (Li x Lj) . Lk. */
PSIMP_API double       psimp_line2_det(psimp_line2 li, psimp_line2 lj, psimp_line2 lk);
/* a1 a2 + b1 b2: cosine of the angle between two normalized lines. */
PSIMP_API double       psimp_line2_dot2d(psimp_line2 l1, psimp_line2 l2);
/* Unoriented angle between two lines, in [0, pi/2] radians. */
PSIMP_API double       psimp_line2_angle(psimp_line2 l1, psimp_line2 l2);
/* Signed distance a x + b y + c of p to a normalized line (positive on the left of the direction (b, -a)). */
PSIMP_API double       psimp_line2_distance(psimp_line2 l, psimp_vec2 p);
/* Euclidean point of a homogeneous one; returns 0 when w == 0 (point at infinity). */
PSIMP_API int          psimp_point2_euclid(psimp_point2 p, psimp_vec2 *out);
/* The homogeneous line through two homogeneous points, p x q (not normalized). */
PSIMP_API psimp_line2  psimp_point2_join(psimp_point2 p, psimp_point2 q);

/* World <-> normalized frame (see psimp_frame). */
PSIMP_API psimp_vec2   psimp_frame_to_world(const psimp_frame *f, psimp_vec2 p);
PSIMP_API psimp_vec2   psimp_frame_from_world(const psimp_frame *f, psimp_vec2 p);
/* A normalized-frame line expressed in world coordinates (still normalized). */
PSIMP_API psimp_line2  psimp_frame_line_to_world(const psimp_frame *f, psimp_line2 l);
PSIMP_API psimp_line2  psimp_frame_line_from_world(const psimp_frame *f, psimp_line2 l);

