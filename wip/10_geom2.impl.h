/* =========================================================================
 * >>geom2   Homogeneous 2D lines and points                               [impl]
 * ========================================================================= */

PSIMP_API psimp_line2 psimp_line2_normalize(psimp_line2 l)
{
    double n = sqrt(l.a * l.a + l.b * l.b);
    psimp_line2 r = {0.0, 0.0, 0.0};
    if (n > 0.0 && psimp__isfinite(n)) { r.a = l.a / n; r.b = l.b / n; r.c = l.c / n; }
    return r;
}

PSIMP_API psimp_line2 psimp_line2_join(psimp_vec2 p, psimp_vec2 q)
{
    /* (p, 1) x (q, 1); direction q - p = (b, -a) */
    psimp_line2 l;
    l.a = p.y - q.y;
    l.b = q.x - p.x;
    l.c = p.x * q.y - p.y * q.x;
    return psimp_line2_normalize(l);
}

PSIMP_API psimp_point2 psimp_line2_meet(psimp_line2 l1, psimp_line2 l2)
{
    psimp_point2 p;
    p.x = l1.b * l2.c - l1.c * l2.b;
    p.y = l1.c * l2.a - l1.a * l2.c;
    p.w = l1.a * l2.b - l1.b * l2.a;
    return p;
}

PSIMP_API double psimp_line2_det(psimp_line2 li, psimp_line2 lj, psimp_line2 lk)
{
    psimp_point2 p = psimp_line2_meet(li, lj);
    return p.x * lk.a + p.y * lk.b + p.w * lk.c;
}

PSIMP_API double psimp_line2_dot2d(psimp_line2 l1, psimp_line2 l2) { return l1.a * l2.a + l1.b * l2.b; }

PSIMP_API double psimp_line2_angle(psimp_line2 l1, psimp_line2 l2)
{
    double s = fabs(l1.a * l2.b - l1.b * l2.a), c = fabs(l1.a * l2.a + l1.b * l2.b);
    return atan2(s, c);
}

PSIMP_API double psimp_line2_distance(psimp_line2 l, psimp_vec2 p) { return l.a * p.x + l.b * p.y + l.c; }

PSIMP_API int psimp_point2_euclid(psimp_point2 p, psimp_vec2 *out)
{
    if (p.w == 0.0) return 0;
    out->x = p.x / p.w;
    out->y = p.y / p.w;
    return psimp__isfinite(out->x) && psimp__isfinite(out->y);
}

PSIMP_API psimp_line2 psimp_point2_join(psimp_point2 p, psimp_point2 q)
{
    psimp_line2 l;
    l.a = p.y * q.w - p.w * q.y;
    l.b = p.w * q.x - p.x * q.w;
    l.c = p.x * q.y - p.y * q.x;
    return l;
}

PSIMP_API psimp_vec2 psimp_frame_to_world(const psimp_frame *f, psimp_vec2 p)
{
    psimp_vec2 r;
    r.x = f->cx + f->scale * p.x;
    r.y = f->cy + f->scale * p.y;
    return r;
}
PSIMP_API psimp_vec2 psimp_frame_from_world(const psimp_frame *f, psimp_vec2 p)
{
    psimp_vec2 r;
    r.x = (p.x - f->cx) / f->scale;
    r.y = (p.y - f->cy) / f->scale;
    return r;
}
PSIMP_API psimp_line2 psimp_frame_line_to_world(const psimp_frame *f, psimp_line2 l)
{
    /* a u + b v + c = 0 with u = (x - cx) / s: a x + b y + (c s - a cx - b cy) = 0 */
    psimp_line2 r;
    r.a = l.a;
    r.b = l.b;
    r.c = l.c * f->scale - l.a * f->cx - l.b * f->cy;
    return r;
}
PSIMP_API psimp_line2 psimp_frame_line_from_world(const psimp_frame *f, psimp_line2 l)
{
    psimp_line2 r;
    r.a = l.a;
    r.b = l.b;
    r.c = (l.c + l.a * f->cx + l.b * f->cy) / f->scale;
    return r;
}
