/* tests/simplify_scenes.h - partitions made by hand for the simplification tests, the fig. 7
 * example and the bench: the arrangement of full lines in a box (each line carries one input
 * segment; T-junctions come from the kinetic partition instead), and building-like segment sets
 * (rectilinear footprints with jitter, roof lines, collinear pieces).
 * Include after polysimp.h. Uses malloc directly (test scaffolding, not library code). */
#ifndef PSIMP_SIMPLIFY_SCENES_H
#define PSIMP_SIMPLIFY_SCENES_H
#include <stdlib.h>
#include <string.h>
#include <math.h>

#define SCENE_MAXF 48 /* longest face cycle */
#if defined(__GNUC__) || defined(__clang__)
#define SCENE_FN static __attribute__((unused))
#else
#define SCENE_FN static
#endif

typedef struct scene_face { int n; int v[SCENE_MAXF]; int l[SCENE_MAXF]; } scene_face;
typedef struct scene {
    int nl, nv, nf, capv, capf;
    double (*L)[3];      /* normalized lines */
    int *boundary;
    double (*P)[2];      /* normalized vertex positions */
    scene_face *f;
} scene;

static unsigned long long scene_rng = 1;
SCENE_FN double scene_uniform(void)
{
    scene_rng ^= scene_rng >> 12; scene_rng ^= scene_rng << 25; scene_rng ^= scene_rng >> 27;
    return (double)((scene_rng * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}
SCENE_FN double scene_range(double a, double b) { return a + (b - a) * scene_uniform(); }

SCENE_FN void scene_meet(const double *x, const double *y, double *out)
{
    double w = x[0] * y[1] - x[1] * y[0];
    out[0] = (x[1] * y[2] - x[2] * y[1]) / w;
    out[1] = (x[2] * y[0] - x[0] * y[2]) / w;
}

SCENE_FN int scene_add_vertex(scene *s, int la, int lb)
{
    (void)0;
    if (s->nv == s->capv) {
        s->capv = s->capv ? 2 * s->capv : 256;
        s->P = (double (*)[2])realloc(s->P, (size_t)s->capv * sizeof(*s->P));
    }
    scene_meet(s->L[la], s->L[lb], s->P[s->nv]);
    return s->nv++;
}

SCENE_FN scene_face *scene_new_face(scene *s)
{
    if (s->nf == s->capf) {
        s->capf = s->capf ? 2 * s->capf : 256;
        s->f = (scene_face *)realloc(s->f, (size_t)s->capf * sizeof(*s->f));
    }
    memset(&s->f[s->nf], 0, sizeof(scene_face));
    return &s->f[s->nf++];
}

SCENE_FN double scene_eval(const double *l, const double *p) { return l[0] * p[0] + l[1] * p[1] + l[2]; }

/* Cuts every face by line li (a full line). Edge k of a face runs from v[k] to v[k + 1] on l[k].
 * New vertices are shared between the two faces of a cut edge through a small (edge -> vertex)
 * memo, so the arrangement stays conforming. Returns 0 when the line passes within 1e-9 of a
 * vertex (the caller drops the line). */
typedef struct scene_memo { int a, b, v; } scene_memo;
SCENE_FN int scene_cut(scene *s, int li)
{
    int nf0 = s->nf, f, k, nm = 0, capm = 64;
    scene_memo *memo = (scene_memo *)malloc((size_t)capm * sizeof(scene_memo));
    const double *L = s->L[li];
    for (f = 0; f < nf0; ++f)
        for (k = 0; k < s->f[f].n; ++k)
            if (fabs(scene_eval(L, s->P[s->f[f].v[k]])) < 1e-9) { free(memo); return 0; }
    for (f = 0; f < nf0; ++f) {
        scene_face F = s->f[f], *A, *B;
        int n = F.n, ka = -1, kb = -1, va = -1, vb = -1, m, i;
        for (k = 0; k < n; ++k) {
            double s0 = scene_eval(L, s->P[F.v[k]]), s1 = scene_eval(L, s->P[F.v[(k + 1) % n]]);
            if (s0 > 0 && s1 < 0) ka = k;
            if (s0 < 0 && s1 > 0) kb = k;
        }
        if (ka < 0 || kb < 0) continue;
        for (i = 0; i < 2; ++i) {
            int kk = i == 0 ? ka : kb, a = F.v[kk], b = F.v[(kk + 1) % n], v = -1, j;
            for (j = 0; j < nm; ++j)
                if ((memo[j].a == a && memo[j].b == b) || (memo[j].a == b && memo[j].b == a)) v = memo[j].v;
            if (v < 0) {
                v = scene_add_vertex(s, F.l[kk], li);
                if (nm == capm) { capm *= 2; memo = (scene_memo *)realloc(memo, (size_t)capm * sizeof(scene_memo)); }
                memo[nm].a = a; memo[nm].b = b; memo[nm].v = v; ++nm;
            }
            if (i == 0) va = v; else vb = v;
        }
        /* positive part: from vb along the edges kb+1 .. ka, then va -> vb on li */
        A = &s->f[f];
        B = scene_new_face(s);
        A = &s->f[f];
        A->n = 0; B->n = 0;
        A->v[A->n] = vb; A->l[A->n++] = F.l[kb];
        for (m = (kb + 1) % n; ; m = (m + 1) % n) {
            A->v[A->n] = F.v[m]; A->l[A->n++] = F.l[m];
            if (m == ka) break;
        }
        A->v[A->n] = va; A->l[A->n++] = li;
        B->v[B->n] = va; B->l[B->n++] = F.l[ka];
        for (m = (ka + 1) % n; ; m = (m + 1) % n) {
            B->v[B->n] = F.v[m]; B->l[B->n++] = F.l[m];
            if (m == kb) break;
        }
        B->v[B->n] = vb; B->l[B->n++] = li;
    }
    /* faces not cut but bordering a cut edge get the new vertex inserted */
    for (f = 0; f < s->nf; ++f) {
        scene_face *F = &s->f[f];
        for (k = 0; k < F->n; ++k) {
            int a = F->v[k], b = F->v[(k + 1) % F->n], j;
            for (j = 0; j < nm; ++j)
                if ((memo[j].a == a && memo[j].b == b) || (memo[j].a == b && memo[j].b == a)) {
                    if (F->n >= SCENE_MAXF) break;
                    memmove(F->v + k + 2, F->v + k + 1, (size_t)(F->n - k - 1) * sizeof(int));
                    memmove(F->l + k + 2, F->l + k + 1, (size_t)(F->n - k - 1) * sizeof(int));
                    F->v[k + 1] = memo[j].v; F->l[k + 1] = F->l[k];
                    F->n++;
                    break;
                }
        }
    }
    free(memo);
    return 1;
}

SCENE_FN void scene_free(scene *s)
{
    free(s->L); free(s->boundary); free(s->P); free(s->f);
    memset(s, 0, sizeof(*s));
}

SCENE_FN int scene_cmp_u64(const void *a, const void *b)
{
    unsigned long long x = *(const unsigned long long *)a, y = *(const unsigned long long *)b;
    return (x > y) - (x < y);
}

/* Builds a partition of the box [x0, x1] x [y0, y1] (world) cut by the full lines through the
 * given world segments (one segment per line); `merges` and `seed` are unused (must be 0).
 * Returns 0 and a valid partition, or -1. Lines that pass through an existing vertex are dropped. */
SCENE_FN void scene_partition_free_malloc(psimp_partition *p);
SCENE_FN int scene_build(const psimp_segment2 *segs, int nseg, const double box[4], int merges,
                       unsigned long long seed, psimp_partition *result)
{
    psimp_partition tmpp, *out = &tmpp;
    scene s;
    psimp_frame fr;
    int i, k, f, nh = 0, nlive;
    int *map_line, *map_vert;
    unsigned long long *keys;
    memset(&s, 0, sizeof(s));
    memset(out, 0, sizeof(*out));
    scene_rng = seed ? seed : 1;
    fr.cx = 0.5 * (box[0] + box[2]); fr.cy = 0.5 * (box[1] + box[3]);
    fr.scale = 0.5 * sqrt((box[2] - box[0]) * (box[2] - box[0]) + (box[3] - box[1]) * (box[3] - box[1]));
    s.L = (double (*)[3])malloc((size_t)(nseg + 4) * sizeof(*s.L));
    s.boundary = (int *)calloc((size_t)(nseg + 4), sizeof(int));
    /* box lines: bottom (y = y0), right, top, left, oriented so the box is on their positive side */
    {
        double hx = 0.5 * (box[2] - box[0]) / fr.scale, hy = 0.5 * (box[3] - box[1]) / fr.scale;
        double B[4][3] = {{0, 1, 0}, {-1, 0, 0}, {0, -1, 0}, {1, 0, 0}};
        B[0][2] = hy; B[1][2] = hx; B[2][2] = hy; B[3][2] = hx;
        for (i = 0; i < 4; ++i) { memcpy(s.L[i], B[i], sizeof(B[i])); s.boundary[i] = 1; }
        s.nl = 4;
        for (i = 0; i < 4; ++i) scene_add_vertex(&s, (i + 3) % 4, i); /* corner before edge i */
        scene_new_face(&s);
        s.f[0].n = 4;
        for (i = 0; i < 4; ++i) { s.f[0].v[i] = i; s.f[0].l[i] = i; }
    }
    map_line = (int *)malloc((size_t)(nseg + 4) * sizeof(int));
    for (i = 0; i < 4; ++i) map_line[i] = -1;
    for (i = 0; i < nseg; ++i) {
        psimp_vec2 a, b;
        psimp_line2 l;
        a.x = (segs[i].x0 - fr.cx) / fr.scale; a.y = (segs[i].y0 - fr.cy) / fr.scale;
        b.x = (segs[i].x1 - fr.cx) / fr.scale; b.y = (segs[i].y1 - fr.cy) / fr.scale;
        l = psimp_line2_join(a, b);
        s.L[s.nl][0] = l.a; s.L[s.nl][1] = l.b; s.L[s.nl][2] = l.c;
        if (fabs(l.c) >= 0.999 * (fabs(l.a) * 0.5 * (box[2] - box[0]) + fabs(l.b) * 0.5 * (box[3] - box[1])) / fr.scale)
            continue; /* misses the box */
        if (!scene_cut(&s, s.nl)) continue;
        map_line[s.nl] = i;
        s.nl++;
    }
    (void)merges; (void)seed;
    /* compact vertices that are still used */
    map_vert = (int *)malloc((size_t)s.nv * sizeof(int));
    for (i = 0; i < s.nv; ++i) map_vert[i] = -1;
    for (f = 0; f < s.nf; ++f) for (k = 0; k < s.f[f].n; ++k) map_vert[s.f[f].v[k]] = 0;
    for (i = 0, nlive = 0; i < s.nv; ++i) if (map_vert[i] == 0) map_vert[i] = nlive++;
    for (f = 0; f < s.nf; ++f) nh += s.f[f].n;
    out->frame = fr;
    memcpy(out->box, box, 4 * sizeof(double));
    out->line_count = (size_t)s.nl;
    out->vertex_count = (size_t)nlive;
    out->face_count = (size_t)s.nf;
    out->halfedge_count = (size_t)nh;
    out->lines = (psimp_partition_line *)calloc((size_t)s.nl, sizeof(psimp_partition_line));
    out->vertices = (psimp_partition_vertex *)calloc((size_t)nlive, sizeof(psimp_partition_vertex));
    out->faces = (psimp_partition_face *)calloc((size_t)s.nf, sizeof(psimp_partition_face));
    out->halfedges = (psimp_partition_halfedge *)calloc((size_t)nh, sizeof(psimp_partition_halfedge));
    out->segment_count = (size_t)nseg;
    out->segments = (psimp_segment2 *)malloc((size_t)(nseg ? nseg : 1) * sizeof(psimp_segment2));
    memcpy(out->segments, segs, (size_t)nseg * sizeof(psimp_segment2));
    out->line_segment_count = (size_t)(s.nl - 4);
    out->line_segments = (psimp_index *)malloc((size_t)(s.nl - 4 + 1) * sizeof(psimp_index));
    for (i = 0; i < s.nl; ++i) {
        psimp_partition_line *pl = &out->lines[i];
        pl->line.a = s.L[i][0]; pl->line.b = s.L[i][1]; pl->line.c = s.L[i][2];
        pl->is_boundary = s.boundary[i];
        if (i >= 4) {
            const psimp_segment2 *g = &segs[map_line[i]];
            double x0 = (g->x0 - fr.cx) / fr.scale, y0 = (g->y0 - fr.cy) / fr.scale;
            double x1 = (g->x1 - fr.cx) / fr.scale, y1 = (g->y1 - fr.cy) / fr.scale;
            pl->fidelity[0] = 0.5 * (x0 * x0 + x1 * x1);
            pl->fidelity[1] = 0.5 * (x0 * y0 + x1 * y1);
            pl->fidelity[2] = 0.5 * (x0 + x1);
            pl->fidelity[3] = 0.5 * (y0 * y0 + y1 * y1);
            pl->fidelity[4] = 0.5 * (y0 + y1);
            pl->fidelity[5] = 1.0;
            pl->segment_first = (psimp_index)(i - 4);
            pl->segment_count = 1;
            out->line_segments[i - 4] = (psimp_index)map_line[i];
        }
    }
    for (i = 0; i < s.nv; ++i)
        if (map_vert[i] >= 0) { out->vertices[map_vert[i]].x = s.P[i][0]; out->vertices[map_vert[i]].y = s.P[i][1]; }
    keys = (unsigned long long *)malloc((size_t)(nh ? nh : 1) * 2 * sizeof(unsigned long long));
    for (f = 0, nh = 0; f < s.nf; ++f) {
        out->faces[f].first = (psimp_index)nh;
        out->faces[f].count = (psimp_index)s.f[f].n;
        for (k = 0; k < s.f[f].n; ++k) {
            psimp_partition_halfedge *e = &out->halfedges[nh];
            int lp = s.f[f].l[(k + s.f[f].n - 1) % s.f[f].n], o = map_vert[s.f[f].v[k]];
            int d = map_vert[s.f[f].v[(k + 1) % s.f[f].n]];
            e->origin = (psimp_index)o; e->line = (psimp_index)s.f[f].l[k]; e->face = (psimp_index)f;
            e->twin = PSIMP_NONE;
            if (lp != s.f[f].l[k]) { out->vertices[o].line0 = (psimp_index)lp; out->vertices[o].line1 = (psimp_index)s.f[f].l[k]; }
            keys[2 * nh] = ((unsigned long long)o << 32) | (unsigned long long)d;
            keys[2 * nh + 1] = (unsigned long long)nh;
            ++nh;
        }
    }
    qsort(keys, (size_t)nh, 2 * sizeof(unsigned long long), scene_cmp_u64);
    for (i = 0; i < nh; ++i) {
        unsigned long long rev = (keys[2 * i] << 32) | (keys[2 * i] >> 32);
        int lo = 0, hi = nh;
        while (lo < hi) { int mid = (lo + hi) / 2; if (keys[2 * mid] < rev) lo = mid + 1; else hi = mid; }
        if (lo < nh && keys[2 * lo] == rev) out->halfedges[keys[2 * i + 1]].twin = (psimp_index)keys[2 * lo + 1];
    }
    /* vertex coordinates from their defining pair (exact meet) */
    for (i = 0; i < nlive; ++i) {
        double q[2];
        scene_meet(s.L[out->vertices[i].line0], s.L[out->vertices[i].line1], q);
        out->vertices[i].x = q[0]; out->vertices[i].y = q[1];
    }
    free(keys); free(map_vert); free(map_line);
    scene_free(&s);
    {
        psimp_result r = psimp_partition_copy(out, result);
        scene_partition_free_malloc(out);
        return r == PSIMP_OK ? 0 : -1;
    }
}

/* Frees the malloc-built temporary of scene_build (the result is a library copy: psimp_partition_free). */
SCENE_FN void scene_partition_free_malloc(psimp_partition *p)
{
    free(p->lines); free(p->vertices); free(p->halfedges); free(p->faces); free(p->segments); free(p->line_segments);
    memset(p, 0, sizeof(*p));
}

/* ---- building-like segment sets (world metres) --------------------------- */

typedef struct scene_segs { int n, cap; psimp_segment2 *s; } scene_segs;
SCENE_FN void scene_segs_add(scene_segs *g, double x0, double y0, double x1, double y1)
{
    if (g->n == g->cap) { g->cap = g->cap ? 2 * g->cap : 64; g->s = (psimp_segment2 *)realloc(g->s, (size_t)g->cap * sizeof(psimp_segment2)); }
    g->s[g->n].x0 = x0; g->s[g->n].y0 = y0; g->s[g->n].x1 = x1; g->s[g->n].y1 = y1;
    g->n++;
}

/* Adds segment p->q rotated by `rot` radians about (ox, oy), split in `pieces` collinear pieces,
 * each jittered by up to jit_deg degrees and jit_m metres. */
SCENE_FN void scene_segs_wall(scene_segs *g, double ox, double oy, double rot, double px, double py, double qx,
                            double qy, int pieces, double jit_deg, double jit_m)
{
    int i;
    double c = cos(rot), s = sin(rot);
    for (i = 0; i < pieces; ++i) {
        double t0 = (double)i / pieces + 0.05 / pieces, t1 = (double)(i + 1) / pieces - 0.05 / pieces;
        double ax = px + (qx - px) * t0, ay = py + (qy - py) * t0, bx = px + (qx - px) * t1, by = py + (qy - py) * t1;
        double mx = 0.5 * (ax + bx), my = 0.5 * (ay + by), ang = scene_range(-jit_deg, jit_deg) * 3.14159265358979323846 / 180.0;
        double dx = 0.5 * (bx - ax), dy = 0.5 * (by - ay), len = sqrt(dx * dx + dy * dy), nx = -dy / len, ny = dx / len;
        double off = scene_range(-jit_m, jit_m), ca = cos(ang), sa = sin(ang);
        double ex = ca * dx - sa * dy, ey = sa * dx + ca * dy;
        mx += off * nx; my += off * ny;
        ax = mx - ex; ay = my - ey; bx = mx + ex; by = my + ey;
        scene_segs_add(g, ox + c * ax - s * ay, oy + s * ax + c * ay, ox + c * bx - s * by, oy + s * bx + c * by);
    }
}

/* A polygon footprint (closed, n corners, local metres) with walls in `pieces` pieces. */
SCENE_FN void scene_segs_polygon(scene_segs *g, double ox, double oy, double rot, const double *xy, int n, int pieces,
                               double jit_deg, double jit_m)
{
    int i;
    for (i = 0; i < n; ++i)
        scene_segs_wall(g, ox, oy, rot, xy[2 * i], xy[2 * i + 1], xy[2 * ((i + 1) % n)], xy[2 * ((i + 1) % n) + 1],
                        pieces, jit_deg, jit_m);
}

/* The L- and U-shaped rectilinear test scene with inner roof lines, rotated by 20 degrees. */
SCENE_FN void scene_segs_lu(scene_segs *g, double jit_deg, double jit_m)
{
    static const double Lsh[] = {0, 0, 14, 0, 14, 6, 6, 6, 6, 16, 0, 16};
    static const double Ush[] = {20, 0, 38, 0, 38, 16, 32, 16, 32, 6, 26, 6, 26, 16, 20, 16};
    double rot = 20.0 * 3.14159265358979323846 / 180.0;
    scene_segs_polygon(g, 0, 0, rot, Lsh, 6, 2, jit_deg, jit_m);
    scene_segs_polygon(g, 0, 0, rot, Ush, 8, 2, jit_deg, jit_m);
    /* roof ridges and hips inside the footprints */
    scene_segs_wall(g, 0, 0, rot, 3, 1, 3, 15, 1, jit_deg, jit_m);
    scene_segs_wall(g, 0, 0, rot, 1, 3, 13, 3, 1, jit_deg, jit_m);
    scene_segs_wall(g, 0, 0, rot, 21, 3, 37, 3, 2, jit_deg, jit_m);
    scene_segs_wall(g, 0, 0, rot, 23, 1, 23, 15, 1, jit_deg, jit_m);
    scene_segs_wall(g, 0, 0, rot, 35, 1, 35, 15, 1, jit_deg, jit_m);
}

/* A footprint with 60 and 120 degree corners (a hexagon and a parallelogram). */
SCENE_FN void scene_segs_hex(scene_segs *g, double jit_deg, double jit_m)
{
    double xy[12], par[8];
    int i;
    for (i = 0; i < 6; ++i) {
        xy[2 * i] = 10 * cos(i * 3.14159265358979323846 / 3.0);
        xy[2 * i + 1] = 10 * sin(i * 3.14159265358979323846 / 3.0);
    }
    par[0] = 14; par[1] = -8; par[2] = 28; par[3] = -8;
    par[4] = 28 + 6; par[5] = -8 + 6 * sqrt(3.0); par[6] = 14 + 6; par[7] = -8 + 6 * sqrt(3.0);
    scene_segs_polygon(g, 0, 0, 0.1, xy, 6, 1, jit_deg, jit_m);
    scene_segs_polygon(g, 0, 0, 0.1, par, 4, 1, jit_deg, jit_m);
}

/* A city for the bench and the tests: `count` buildings (rectangles, L and U shapes of random
 * sizes and orientations, walls in 1 to 3 jittered pieces, a ridge and two hips each) on a
 * jittered grid 45 m apart. */
SCENE_FN void scene_segs_city(int count, unsigned long long seed, scene_segs *g)
{
    int b, side = 1;
    memset(g, 0, sizeof(*g));
    scene_rng = seed;
    while (side * side < count) ++side;
    for (b = 0; b < count; ++b) {
        double ox = (b % side) * 45.0 + scene_range(-4, 4), oy = (b / side) * 45.0 + scene_range(-4, 4);
        double rot = scene_range(0, 3.14159265358979), w = scene_range(12, 30), h = scene_range(10, 24);
        double a = scene_range(0.3, 0.7) * w, c = scene_range(0.3, 0.7) * h;
        int kind = (int)(scene_uniform() * 3), pieces = 1 + (int)(scene_uniform() * 3);
        double xy[16];
        int n;
        if (kind == 0) { /* rectangle */
            double q[8] = {0, 0, 0, 0, 0, 0, 0, 0};
            q[2] = w; q[4] = w; q[5] = h; q[7] = h;
            memcpy(xy, q, sizeof(q)); n = 4;
        } else if (kind == 1) { /* L */
            double q[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
            q[2] = w; q[4] = w; q[5] = c; q[6] = a; q[7] = c; q[8] = a; q[9] = h; q[11] = h;
            memcpy(xy, q, sizeof(q)); n = 6;
        } else { /* U */
            double q[16] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
            double t = w / 3;
            q[2] = w; q[4] = w; q[5] = h; q[6] = w - t; q[7] = h; q[8] = w - t; q[9] = c;
            q[10] = t; q[11] = c; q[12] = t; q[13] = h; q[15] = h;
            memcpy(xy, q, sizeof(q)); n = 8;
        }
        scene_segs_polygon(g, ox, oy, rot, xy, n, pieces, 1.0, 0.05);
        /* roof lines: a ridge along the long side and two hips */
        scene_segs_wall(g, ox, oy, rot, 1, h * 0.5, w - 1, h * 0.5, pieces, 1.0, 0.05);
        scene_segs_wall(g, ox, oy, rot, w * 0.25, 1, w * 0.25, h - 1, 1, 1.0, 0.05);
        scene_segs_wall(g, ox, oy, rot, w * 0.75, 1, w * 0.75, h * 0.5 - 1, 1, 1.0, 0.05);
    }
}

/* A dense old town of over-detected, noisy lines, like the segments of a real airborne tile:
 * blocks of row houses (5 to 9 m wide, 8 to 14 m deep) along streets 8 m wide, each house's
 * walls detected on their own (a party wall twice, a few centimetres apart), walls in 2 to 5
 * pieces jittered by 2 degrees and 8 cm, a ridge in pieces, and 2 to 4 spurious short lines
 * (0.5 to 2 m, any direction) per house. `houses`: about that many houses, in rows of 6 to 12. */
SCENE_FN void scene_segs_oldtown(int houses, unsigned long long seed, scene_segs *g)
{
    int rows = 0, side = 1, made = 0;
    memset(g, 0, sizeof(*g));
    scene_rng = seed;
    while (side * side * 9 < houses) ++side;
    while (made < houses) {
        int n = 6 + (int)(scene_uniform() * 7), k;
        double depth = scene_range(8, 14), ox = (rows % side) * 90.0 + scene_range(-3, 3);
        double oy = (rows / side) * 2.0 * (14.0 + 8.0) + scene_range(-2, 2), rot = scene_range(-0.15, 0.15), x = 0.0;
        for (k = 0; k < n && made < houses; ++k, ++made) {
            double w = scene_range(5, 9), d = depth + scene_range(-1, 1), xy[8], q;
            int j, sp = 2 + (int)(scene_uniform() * 3);
            xy[0] = x; xy[1] = 0; xy[2] = x + w; xy[3] = 0; xy[4] = x + w; xy[5] = d; xy[6] = x; xy[7] = d;
            scene_segs_polygon(g, ox, oy, rot, xy, 4, 2 + (int)(scene_uniform() * 4), 2.0, 0.08);
            scene_segs_wall(g, ox, oy, rot, x + 0.5, 0.5 * d, x + w - 0.5, 0.5 * d, 1 + (int)(scene_uniform() * 2), 2.0, 0.08);
            for (j = 0; j < sp; ++j) {
                double cx = x + scene_range(0.5, w - 0.5), cy = scene_range(0.5, d - 0.5), a = scene_range(0, 3.14159265358979);
                double len = scene_range(0.5, 2.0);
                q = 0.5 * len;
                scene_segs_wall(g, ox, oy, rot, cx - q * cos(a), cy - q * sin(a), cx + q * cos(a), cy + q * sin(a), 1, 0.0, 0.0);
            }
            x += w + scene_range(0.02, 0.06); /* the next house's wall, detected apart */
        }
        ++rows;
    }
}

/* ---- noisy, split, over-detected building outlines with their ground truth (issue 17) ---- */

/* One detected wall p->q (world): cut into 1 to 4 pieces at random places with gaps of up to
 * 0.4 m and ends stopping up to 0.3 m short of the corners; each piece turned by up to jit_deg
 * degrees about its middle and moved by up to jit_m metres across; 40% of the pieces detected a
 * second time, 2 to 8 cm apart, with ends up to 0.5 m off and a jitter of their own. */
SCENE_FN void scene_segs_detected_wall(scene_segs *g, double px, double py, double qx, double qy, double jit_deg,
                                     double jit_m)
{
    double dx = qx - px, dy = qy - py, len = sqrt(dx * dx + dy * dy), cut[5];
    int k, n = 1 + (int)(scene_uniform() * 4), dup;
    if (!(len > 0.0)) return;
    while (n > 1 && len / n < 2.0) --n;
    cut[0] = scene_range(0.0, 0.3) / len;
    cut[n] = 1.0 - scene_range(0.0, 0.3) / len;
    for (k = 1; k < n; ++k) cut[k] = ((double)k + scene_range(-0.3, 0.3)) / n;
    for (k = 0; k < n; ++k) {
        double t0 = cut[k] + (k > 0 ? scene_range(0.0, 0.2) / len : 0.0);
        double t1 = cut[k + 1] - (k + 1 < n ? scene_range(0.0, 0.2) / len : 0.0);
        for (dup = 0; dup < 2; ++dup) {
            double a0 = t0, a1 = t1, off = 0.0, ang, mx, my, hx, hy, ca, sa, ex, ey, nx = -dy / len, ny = dx / len;
            if (dup == 1) {
                if (scene_uniform() >= 0.4) break;
                a0 += scene_range(-0.5, 0.5) / len; a1 += scene_range(-0.5, 0.5) / len;
                if (a0 < 0.0) a0 = 0.0;
                if (a1 > 1.0) a1 = 1.0;
                if (!(a1 - a0 > 0.5 / len)) break;
                off = scene_range(0.02, 0.08) * (scene_uniform() < 0.5 ? -1.0 : 1.0);
            }
            ang = scene_range(-jit_deg, jit_deg) * 3.14159265358979323846 / 180.0;
            off += scene_range(-jit_m, jit_m);
            mx = px + dx * 0.5 * (a0 + a1) + off * nx; my = py + dy * 0.5 * (a0 + a1) + off * ny;
            hx = 0.5 * dx * (a1 - a0); hy = 0.5 * dy * (a1 - a0);
            ca = cos(ang); sa = sin(ang);
            ex = ca * hx - sa * hy; ey = sa * hx + ca * hy;
            scene_segs_add(g, mx - ex, my - ey, mx + ex, my + ey);
        }
    }
}

/* A city of `count` buildings in blocks of up to four (2 x 2, 3 to 8 m apart, streets 15 m wide),
 * each block turned its own way: rectangles, L, U and T shapes (85%) and non-rectilinear
 * footprints (a parallelogram of 60 to 75 degrees, a trapezoid, a rectangle with a 45 degree
 * corner cut off). g: the detected outline segments (scene_segs_detected_wall); truth: the true
 * outline edges, one segment per edge. Both are reset first. */
SCENE_FN void scene_segs_noisy_city(int count, unsigned long long seed, double jit_deg, double jit_m, scene_segs *g,
                                  scene_segs *truth)
{
    int blocks = (count + 3) / 4, side = 1, b, made = 0;
    memset(g, 0, sizeof(*g));
    memset(truth, 0, sizeof(*truth));
    scene_rng = seed;
    while (side * side < blocks) ++side;
    for (b = 0; b < blocks && made < count; ++b) {
        double bx = (b % side) * 75.0 + scene_range(-3, 3), by = (b / side) * 75.0 + scene_range(-3, 3);
        double rot = scene_range(0, 3.14159265358979), c = cos(rot), s = sin(rot), colx = 0.0;
        int i;
        for (i = 0; i < 4 && made < count; ++i, ++made) {
            double w = scene_range(9, 25), h = scene_range(8, 24), xy[16], gx = (i / 2) * 30.0, gy;
            double u = scene_uniform(), a = scene_range(0.3, 0.7) * w, e = scene_range(0.3, 0.7) * h;
            int n = 4, k;
            if (i % 2 == 0) colx = 0.0; /* two columns of two, one above the other */
            gy = colx;
            colx += h + scene_range(3, 8);
            {
                if (u < 0.35) { /* rectangle */
                    double q[8] = {0, 0, 0, 0, 0, 0, 0, 0};
                    q[2] = w; q[4] = w; q[5] = h; q[7] = h; memcpy(xy, q, sizeof(q)); n = 4;
                } else if (u < 0.57) { /* L */
                    double q[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
                    q[2] = w; q[4] = w; q[5] = e; q[6] = a; q[7] = e; q[8] = a; q[9] = h; q[11] = h;
                    memcpy(xy, q, sizeof(q)); n = 6;
                } else if (u < 0.72) { /* U */
                    double q[16] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, t = w / 3;
                    q[2] = w; q[4] = w; q[5] = h; q[6] = w - t; q[7] = h; q[8] = w - t; q[9] = e;
                    q[10] = t; q[11] = e; q[12] = t; q[13] = h; q[15] = h;
                    memcpy(xy, q, sizeof(q)); n = 8;
                } else if (u < 0.85) { /* T: a bar on top of a stem */
                    double q[16] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, t0 = 0.3 * w, t1 = 0.7 * w;
                    q[0] = t0; q[2] = t1; q[4] = t1; q[5] = e; q[6] = w; q[7] = e; q[8] = w; q[9] = h;
                    q[11] = h; q[13] = e; q[14] = t0; q[15] = e;
                    memcpy(xy, q, sizeof(q)); n = 8;
                } else if (u < 0.90) { /* parallelogram */
                    double sk = h / tan(scene_range(60, 75) * 3.14159265358979323846 / 180.0);
                    double q[8] = {0, 0, 0, 0, 0, 0, 0, 0};
                    q[2] = w - sk; q[4] = w; q[5] = h; q[6] = sk; q[7] = h; memcpy(xy, q, sizeof(q)); n = 4;
                } else if (u < 0.95) { /* trapezoid */
                    double q[8] = {0, 0, 0, 0, 0, 0, 0, 0};
                    q[2] = w; q[4] = 0.75 * w; q[5] = h; q[6] = 0.25 * w; q[7] = h; memcpy(xy, q, sizeof(q)); n = 4;
                } else { /* a corner cut at 45 degrees */
                    double q[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, cc = 0.3 * (w < h ? w : h);
                    q[2] = w - cc; q[4] = w; q[5] = cc; q[6] = w; q[7] = h; q[9] = h;
                    memcpy(xy, q, sizeof(q)); n = 5;
                }
                for (k = 0; k < n; ++k) {
                    double x0 = gx + xy[2 * k], y0 = gy + xy[2 * k + 1];
                    double x1 = gx + xy[2 * ((k + 1) % n)], y1 = gy + xy[2 * ((k + 1) % n) + 1];
                    double wx0 = bx + c * x0 - s * y0, wy0 = by + s * x0 + c * y0;
                    double wx1 = bx + c * x1 - s * y1, wy1 = by + s * x1 + c * y1;
                    scene_segs_add(truth, wx0, wy0, wx1, wy1);
                    scene_segs_detected_wall(g, wx0, wy0, wx1, wy1, jit_deg, jit_m);
                }
            }
        }
    }
}

/* Bounding box of segments with a margin. */
SCENE_FN void scene_segs_box(const scene_segs *g, double margin, double box[4])
{
    int i;
    box[0] = box[1] = 1e300; box[2] = box[3] = -1e300;
    for (i = 0; i < g->n; ++i) {
        double xs[2], ys[2];
        int k;
        xs[0] = g->s[i].x0; xs[1] = g->s[i].x1; ys[0] = g->s[i].y0; ys[1] = g->s[i].y1;
        for (k = 0; k < 2; ++k) {
            if (xs[k] < box[0]) box[0] = xs[k];
            if (xs[k] > box[2]) box[2] = xs[k];
            if (ys[k] < box[1]) box[1] = ys[k];
            if (ys[k] > box[3]) box[3] = ys[k];
        }
    }
    box[0] -= margin; box[1] -= margin; box[2] += margin; box[3] += margin;
}

/* Length of the true outline `truth` that an edge of p follows: the parts of the truth edges
 * (sampled every 5 cm) within tol metres of an edge of p running within max_deg degrees of the
 * truth edge's direction. *kept and *total in metres. Edges found through a grid of 1 m cells
 * over the truth's box (each edge entered in the cells within 1 m of its samples). */
typedef struct scene_cell_edge { long cell; int edge; } scene_cell_edge;
SCENE_FN int scene_cmp_cell_edge(const void *x, const void *y)
{
    const scene_cell_edge *a = (const scene_cell_edge *)x, *b = (const scene_cell_edge *)y;
    if (a->cell != b->cell) return a->cell < b->cell ? -1 : 1;
    return a->edge < b->edge ? -1 : (a->edge > b->edge);
}
SCENE_FN void scene_outline_kept(const psimp_partition *p, const scene_segs *truth, double tol, double max_deg,
                               double *kept, double *total)
{
    psimp_segment2 *e = NULL;
    size_t ne = 0, i, nc = 0, capc = 0;
    scene_cell_edge *ce = NULL;
    double box[4], cosmax = cos(max_deg * 3.14159265358979323846 / 180.0);
    long gw, gh;
    int t;
    *kept = 0.0; *total = 0.0;
    if (truth->n == 0 || psimp_partition_edges_world(p, &e, &ne) != PSIMP_OK) return;
    scene_segs_box(truth, 2.0, box);
    gw = (long)ceil(box[2] - box[0]) + 1; gh = (long)ceil(box[3] - box[1]) + 1;
    for (i = 0; i < ne; ++i) {
        double dx = e[i].x1 - e[i].x0, dy = e[i].y1 - e[i].y0, len = sqrt(dx * dx + dy * dy);
        long ns = (long)ceil(len / 0.5) + 1, k, last = -1;
        for (k = 0; k <= ns; ++k) {
            double x = e[i].x0 + dx * k / ns - box[0], y = e[i].y0 + dy * k / ns - box[1];
            long cx = (long)floor(x), cy = (long)floor(y), ix, iy;
            if (cx < -1 || cy < -1 || cx > gw || cy > gh) continue;
            for (iy = cy - 1; iy <= cy + 1; ++iy)
                for (ix = cx - 1; ix <= cx + 1; ++ix) {
                    if (ix < 0 || iy < 0 || ix >= gw || iy >= gh || iy * gw + ix == last) continue;
                    if (nc == capc) {
                        capc = capc ? 2 * capc : 4096;
                        ce = (scene_cell_edge *)realloc(ce, capc * sizeof(*ce));
                    }
                    ce[nc].cell = iy * gw + ix; ce[nc].edge = (int)i; ++nc;
                }
            last = cy * gw + cx;
        }
    }
    qsort(ce, nc, sizeof(*ce), scene_cmp_cell_edge);
    for (t = 0; t < truth->n; ++t) {
        const psimp_segment2 *s = &truth->s[t];
        double dx = s->x1 - s->x0, dy = s->y1 - s->y0, len = sqrt(dx * dx + dy * dy);
        long ns = (long)ceil(len / 0.05), k;
        if (!(len > 0.0)) continue;
        *total += len;
        for (k = 0; k < ns; ++k) {
            double x = s->x0 + dx * (k + 0.5) / ns, y = s->y0 + dy * (k + 0.5) / ns;
            long cell = (long)floor(y - box[1]) * gw + (long)floor(x - box[0]);
            size_t lo = 0, hi = nc, j;
            while (lo < hi) { size_t mid = (lo + hi) / 2; if (ce[mid].cell < cell) lo = mid + 1; else hi = mid; }
            for (j = lo; j < nc && ce[j].cell == cell; ++j) {
                const psimp_segment2 *q = &e[ce[j].edge];
                double ex = q->x1 - q->x0, ey = q->y1 - q->y0, el2 = ex * ex + ey * ey, u, px, py;
                if (!(el2 > 0.0) || fabs(ex * dx + ey * dy) < cosmax * sqrt(el2) * len) continue;
                u = ((x - q->x0) * ex + (y - q->y0) * ey) / el2;
                u = u < 0.0 ? 0.0 : (u > 1.0 ? 1.0 : u);
                px = q->x0 + u * ex - x; py = q->y0 + u * ey - y;
                if (px * px + py * py <= tol * tol) { *kept += len / ns; break; }
            }
        }
    }
    free(ce);
    psimp_partition_free_array(p, e, ne * sizeof(*e));
}

/* Non-box lines of a partition. */
SCENE_FN size_t scene_inner_lines(const psimp_partition *p)
{
    size_t i, n = 0;
    for (i = 0; i < p->line_count; ++i) n += !p->lines[i].is_boundary;
    return n;
}
#endif
