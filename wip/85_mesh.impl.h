/* =========================================================================
 * >>mesh   Mesh checker and CityJSON writer                                [impl]
 * =========================================================================
 * Shell ids: 0 for faces of no building (an open surface is fine there), building + 1 else.
 * Geometry per face is computed relative to its first vertex, so UTM coordinates keep their
 * digits. The CityJSON writer goes through a 4 KiB buffer and formats integers itself (no
 * printf: it works under POLYSIMP_NO_STDIO and gives the same bytes everywhere). */

PSIMP_API psimp_mesh_check_options psimp_mesh_check_options_default(void)
{
    psimp_mesh_check_options o;
    memset(&o, 0, sizeof o);
    return o;
}

static void psimp__mesh_problem(psimp_mesh_check_report *r, int kind, size_t face, psimp_index v0, psimp_index v1,
                                double value)
{
    if (r->problem_count < PSIMP_MESH_MAX_PROBLEMS) {
        psimp_mesh_problem *p = &r->problems[r->problem_count];
        p->kind = kind;
        p->face = (psimp_index)face;
        p->v0 = v0;
        p->v1 = v1;
        p->value = value;
    }
    r->problem_count++;
}

/* Building of face f, PSIMP_NONE for none; a mesh without groups is one building (0). */
static psimp_index psimp__mesh_building(const psimp_mesh *m, size_t f)
{
    psimp_index g;
    if (!m->face_group || !m->groups) return 0;
    g = m->face_group[f];
    if (g >= m->group_count) return PSIMP_NONE;
    return m->groups[g].building;
}

static int psimp__mesh_kind(const psimp_mesh *m, size_t f)
{
    psimp_index g;
    if (!m->face_group || !m->groups) return PSIMP_SURFACE_NONE;
    g = m->face_group[f];
    return g < m->group_count ? m->groups[g].kind : PSIMP_SURFACE_NONE;
}

static double psimp__mesh_orient2(const double *a, const double *b, const double *c)
{
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
}
static int psimp__mesh_on_seg(const double *a, const double *b, const double *c)
{
    return c[0] >= (a[0] < b[0] ? a[0] : b[0]) && c[0] <= (a[0] > b[0] ? a[0] : b[0]) &&
           c[1] >= (a[1] < b[1] ? a[1] : b[1]) && c[1] <= (a[1] > b[1] ? a[1] : b[1]);
}
/* Closed segments ab and cd meet (orientation tests with a relative zero band). */
static int psimp__mesh_seg_meet(const double *a, const double *b, const double *c, const double *d)
{
    double s = fabs(b[0] - a[0]) + fabs(b[1] - a[1]) + fabs(d[0] - c[0]) + fabs(d[1] - c[1]);
    double eps = 1e-12 * s * s, o1 = psimp__mesh_orient2(a, b, c), o2 = psimp__mesh_orient2(a, b, d);
    double o3 = psimp__mesh_orient2(c, d, a), o4 = psimp__mesh_orient2(c, d, b);
    int s1 = o1 > eps ? 1 : (o1 < -eps ? -1 : 0), s2 = o2 > eps ? 1 : (o2 < -eps ? -1 : 0);
    int s3 = o3 > eps ? 1 : (o3 < -eps ? -1 : 0), s4 = o4 > eps ? 1 : (o4 < -eps ? -1 : 0);
    if (s1 * s2 < 0 && s3 * s4 < 0) return 1;
    if (s1 == 0 && psimp__mesh_on_seg(a, b, c)) return 1;
    if (s2 == 0 && psimp__mesh_on_seg(a, b, d)) return 1;
    if (s3 == 0 && psimp__mesh_on_seg(c, d, a)) return 1;
    if (s4 == 0 && psimp__mesh_on_seg(c, d, b)) return 1;
    return 0;
}

/* Geometry of one face: planarity, degeneracy, self-intersection. xy: scratch of 2 n doubles. */
static void psimp__mesh_check_face(const psimp_mesh *m, size_t f, double ptol, double atol, double *xy,
                                   psimp_mesh_check_report *r)
{
    const psimp_index *ix = m->face_indices + m->face_offsets[f];
    size_t n = m->face_offsets[f + 1] - m->face_offsets[f], i, j;
    const double *o = m->positions + 3 * (size_t)ix[0];
    double N[3] = {0.0, 0.0, 0.0}, c[3] = {0.0, 0.0, 0.0}, len, err = 0.0, area;
    int axis, degenerate = 0;
    for (i = 0; i < n; ++i) {
        const double *p = m->positions + 3 * (size_t)ix[i], *q = m->positions + 3 * (size_t)ix[(i + 1) % n];
        double px = p[0] - o[0], py = p[1] - o[1], pz = p[2] - o[2], qx = q[0] - o[0], qy = q[1] - o[1], qz = q[2] - o[2];
        N[0] += (py - qy) * (pz + qz);
        N[1] += (pz - qz) * (px + qx);
        N[2] += (px - qx) * (py + qy);
        c[0] += px; c[1] += py; c[2] += pz;
        if (ix[i] == ix[(i + 1) % n] || fabs(px - qx) + fabs(py - qy) + fabs(pz - qz) < 1e-9) degenerate = 1;
        for (j = i + 1; j < n && !degenerate; ++j)
            if (ix[i] == ix[j]) degenerate = 1;
    }
    len = sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2]);
    area = 0.5 * len;
    if (degenerate || !(area >= atol)) {
        r->degenerate_faces++;
        psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_DEGENERATE, f, ix[0], PSIMP_NONE, area);
        return;
    }
    for (i = 0; i < 3; ++i) { c[i] /= (double)n; N[i] /= len; }
    for (i = 0; i < n; ++i) {
        const double *p = m->positions + 3 * (size_t)ix[i];
        double d = fabs((p[0] - o[0] - c[0]) * N[0] + (p[1] - o[1] - c[1]) * N[1] + (p[2] - o[2] - c[2]) * N[2]);
        if (d > err) err = d;
    }
    if (err > r->max_planarity_error) r->max_planarity_error = err;
    if (err > ptol) {
        r->nonplanar_faces++;
        psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_NONPLANAR, f, PSIMP_NONE, PSIMP_NONE, err);
    }
    axis = fabs(N[0]) > fabs(N[1]) ? (fabs(N[0]) > fabs(N[2]) ? 0 : 2) : (fabs(N[1]) > fabs(N[2]) ? 1 : 2);
    for (i = 0; i < n; ++i) { /* project along the dominant normal axis */
        const double *p = m->positions + 3 * (size_t)ix[i];
        xy[2 * i] = p[(axis + 1) % 3] - o[(axis + 1) % 3];
        xy[2 * i + 1] = p[(axis + 2) % 3] - o[(axis + 2) % 3];
    }
    for (i = 0; i < n; ++i)
        for (j = i + 2; j < n; ++j) {
            if (i == 0 && j == n - 1) continue; /* adjacent through the wrap */
            if (psimp__mesh_seg_meet(xy + 2 * i, xy + 2 * ((i + 1) % n), xy + 2 * j, xy + 2 * ((j + 1) % n))) {
                r->self_intersecting_faces++;
                psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_SELF_INTERSECTION, f, ix[i], ix[j], 0.0);
                return;
            }
        }
}

typedef struct psimp__mesh_edge { uint64_t key; psimp_index shell, face; int dir; } psimp__mesh_edge;
static int psimp__mesh_cmp_edge(const void *a, const void *b, void *ctx)
{
    const psimp__mesh_edge *x = (const psimp__mesh_edge *)a, *y = (const psimp__mesh_edge *)b;
    (void)ctx;
    if (x->shell != y->shell) return x->shell < y->shell ? -1 : 1;
    return (x->key > y->key) - (x->key < y->key);
}

static psimp_index psimp__mesh_shell(const psimp_mesh *m, size_t f, int single)
{
    psimp_index b;
    if (single) return 1;
    b = psimp__mesh_building(m, f);
    return b == PSIMP_NONE ? 0 : b + 1;
}

/* Edge use per shell: orientation, boundary, non-manifold; marks shells that are not closed. */
static void psimp__mesh_check_edges(const psimp_mesh *m, psimp__mesh_edge *e, size_t ne, int require_closed,
                                    unsigned char *open, psimp_mesh_check_report *r)
{
    size_t i, j;
    for (i = 0; i < ne; i = j) {
        psimp_index s = e[i].shell;
        size_t k;
        int fwd = 0, bwd = 0;
        for (j = i; j < ne && e[j].shell == s && e[j].key == e[i].key; ++j) {}
        for (k = i; k < j; ++k) { if (e[k].dir) fwd++; else bwd++; }
        r->edges++;
        if (j - i == 2 && fwd == 1) continue;
        open[s] = 1;
        if (j - i > 2) {
            r->nonmanifold_edges++;
            psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_NONMANIFOLD, e[i].face, (psimp_index)(e[i].key >> 32),
                                (psimp_index)(e[i].key & 0xFFFFFFFFu), (double)(j - i));
        } else if (j - i == 2) {
            r->orientation_errors++;
            psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_ORIENTATION, e[i].face, (psimp_index)(e[i].key >> 32),
                                (psimp_index)(e[i].key & 0xFFFFFFFFu), 0.0);
        } else {
            r->boundary_edges++;
            if (require_closed && s != 0)
                psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_BOUNDARY, e[i].face, (psimp_index)(e[i].key >> 32),
                                    (psimp_index)(e[i].key & 0xFFFFFFFFu), 0.0);
        }
    }
    (void)m;
}

PSIMP_API psimp_result psimp_mesh_check(const psimp_mesh *m, const psimp_mesh_check_options *opt,
                                        psimp_mesh_check_report *r)
{
    double ptol = (opt && opt->planarity_tolerance > 0.0) ? opt->planarity_tolerance : 0.01;
    double atol = (opt && opt->area_tolerance > 0.0) ? opt->area_tolerance : 1e-8;
    int single = opt ? opt->single_shell : 0, req = opt ? opt->require_closed : 0;
    void *ctx = opt ? opt->alloc_ctx : NULL;
    size_t f, i, ne = 0, maxn = 3, S = 2, N;
    psimp__mesh_edge *e = NULL;
    double *xy = NULL, *vol = NULL;
    unsigned char *open = NULL, *has = NULL;
    psimp_result res = PSIMP_OK;
    if (!r) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(r, 0, sizeof(*r));
    if (!m || (m->face_count && !m->face_offsets) || (m->vertex_count && !m->positions)) return PSIMP_ERR_INVALID_ARGUMENT;
    r->faces = m->face_count;
    r->vertices = m->vertex_count;
    N = m->face_count ? m->face_offsets[m->face_count] : 0;
    if (N && !m->face_indices) return PSIMP_ERR_INVALID_ARGUMENT;
    for (f = 0; f < m->face_count; ++f) {
        psimp_index b = psimp__mesh_building(m, f);
        if (m->face_offsets[f + 1] < m->face_offsets[f] || m->face_offsets[f + 1] > N) return PSIMP_ERR_INVALID_ARGUMENT;
        if (m->face_offsets[f + 1] - m->face_offsets[f] > maxn) maxn = m->face_offsets[f + 1] - m->face_offsets[f];
        if (!single && b != PSIMP_NONE && (size_t)b + 2 > S) S = (size_t)b + 2;
    }
    e = PSIMP__CAST(psimp__mesh_edge *, psimp__alloc_array(ctx, N ? N : 1, sizeof(*e)));
    xy = PSIMP__CAST(double *, psimp__alloc_array(ctx, maxn, 2 * sizeof(double)));
    vol = PSIMP__CAST(double *, psimp__calloc_array(ctx, S, sizeof(double)));
    open = PSIMP__CAST(unsigned char *, psimp__calloc_array(ctx, S, 1));
    has = PSIMP__CAST(unsigned char *, psimp__calloc_array(ctx, S, 1));
    if (!e || !xy || !vol || !open || !has) { res = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (f = 0; f < m->face_count; ++f) {
        size_t s = m->face_offsets[f], n = m->face_offsets[f + 1] - s, bad = n < 3;
        psimp_index sh = psimp__mesh_shell(m, f, single);
        for (i = 0; i < n; ++i) if (m->face_indices[s + i] >= m->vertex_count) bad = 1;
        has[sh] = 1;
        if (bad) {
            r->index_errors++;
            open[sh] = 1;
            psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_INDEX, f, PSIMP_NONE, PSIMP_NONE, 0.0);
            continue;
        }
        psimp__mesh_check_face(m, f, ptol, atol, xy, r);
        for (i = 0; i < n; ++i) {
            uint64_t u = m->face_indices[s + i], v = m->face_indices[s + (i + 1) % n];
            e[ne].key = u < v ? (u << 32 | v) : (v << 32 | u);
            e[ne].dir = u < v;
            e[ne].shell = sh;
            e[ne].face = (psimp_index)f;
            ne++;
        }
    }
    if ((res = psimp__sort(ctx, e, ne, sizeof(*e), psimp__mesh_cmp_edge, NULL)) != PSIMP_OK) goto done;
    psimp__mesh_check_edges(m, e, ne, req, open, r);
    for (f = 0; f < m->face_count; ++f) { /* signed volumes, relative to the shell's first vertex */
        size_t s = m->face_offsets[f], n = m->face_offsets[f + 1] - s;
        psimp_index sh = psimp__mesh_shell(m, f, single);
        const double *o, *a;
        if (open[sh] || n < 3) continue;
        o = m->positions;  /* any fixed point works for a closed shell: the mesh's first vertex */
        a = m->positions + 3 * (size_t)m->face_indices[s];
        for (i = 1; i + 1 < n; ++i) {
            const double *b = m->positions + 3 * (size_t)m->face_indices[s + i];
            const double *c = m->positions + 3 * (size_t)m->face_indices[s + i + 1];
            double ax = a[0] - o[0], ay = a[1] - o[1], az = a[2] - o[2], bx = b[0] - o[0], by = b[1] - o[1];
            double bz = b[2] - o[2], cx = c[0] - o[0], cy = c[1] - o[1], cz = c[2] - o[2];
            vol[sh] += (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)) / 6.0;
        }
    }
    for (i = 0; i < S; ++i) {
        if (!has[i]) continue;
        r->shells++;
        if (open[i]) continue;
        r->closed_shells++;
        if (!(vol[i] > 0.0)) {
            r->inverted_shells++;
            psimp__mesh_problem(r, PSIMP_MESH_PROBLEM_INVERTED, 0, (psimp_index)i, PSIMP_NONE, vol[i]);
        }
    }
    r->valid = r->problem_count == 0;
done:
    psimp__free(ctx, e, (N ? N : 1) * sizeof(*e));
    psimp__free(ctx, xy, maxn * 2 * sizeof(double));
    psimp__free(ctx, vol, S * sizeof(double));
    psimp__free(ctx, open, S);
    psimp__free(ctx, has, S);
    if (res != PSIMP_OK) memset(r, 0, sizeof(*r));
    return res;
}

/* ---- CityJSON ---- */
PSIMP_API psimp_cityjson_options psimp_cityjson_options_default(void)
{
    psimp_cityjson_options o;
    memset(&o, 0, sizeof o);
    return o;
}

typedef struct psimp__cj_out {
    psimp_mesh_write_fn write;
    void *user;
    size_t n;
    int failed;
    char buf[4096];
} psimp__cj_out;

static void psimp__cj_flush(psimp__cj_out *o)
{
    if (o->n && !o->failed && o->write(o->user, o->buf, o->n) != 0) o->failed = 1;
    o->n = 0;
}
static void psimp__cj_puts(psimp__cj_out *o, const char *s)
{
    while (*s) {
        if (o->n == sizeof o->buf) psimp__cj_flush(o);
        o->buf[o->n++] = *s++;
    }
}
static void psimp__cj_int(psimp__cj_out *o, long long v)
{
    char d[24];
    int n = 0;
    unsigned long long u = v < 0 ? (unsigned long long)(-(v + 1)) + 1u : (unsigned long long)v;
    if (v < 0) psimp__cj_puts(o, "-");
    do { d[n++] = (char)('0' + (int)(u % 10u)); u /= 10u; } while (u && n < 23);
    while (n > 0) {
        char c[2];
        c[0] = d[--n];
        c[1] = '\0';
        psimp__cj_puts(o, c);
    }
}
/* A JSON string with ", \ and control characters escaped. */
static void psimp__cj_string(psimp__cj_out *o, const char *s)
{
    static const char hex[] = "0123456789abcdef";
    char e[7];
    psimp__cj_puts(o, "\"");
    for (; *s; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\') { e[0] = '\\'; e[1] = (char)c; e[2] = '\0'; }
        else if (c < 0x20) { e[0] = '\\'; e[1] = 'u'; e[2] = '0'; e[3] = '0'; e[4] = hex[c >> 4]; e[5] = hex[c & 15]; e[6] = '\0'; }
        else { e[0] = (char)c; e[1] = '\0'; }
        psimp__cj_puts(o, e);
    }
    psimp__cj_puts(o, "\"");
}

/* 1 when the faces list[0..n) use every edge once in each direction. e: scratch. */
static psimp_result psimp__cj_closed(const psimp_mesh *m, const psimp_index *list, size_t n, psimp__mesh_edge *e,
                                     void *ctx, int *closed)
{
    size_t i, k, ne = 0;
    psimp_result r;
    *closed = 1;
    for (i = 0; i < n; ++i) {
        size_t s = m->face_offsets[list[i]], c = m->face_offsets[list[i] + 1] - s;
        for (k = 0; k < c; ++k) {
            uint64_t u = m->face_indices[s + k], v = m->face_indices[s + (k + 1) % c];
            e[ne].key = u < v ? (u << 32 | v) : (v << 32 | u);
            e[ne].dir = u < v;
            e[ne].shell = 0;
            e[ne].face = list[i];
            ne++;
        }
    }
    if ((r = psimp__sort(ctx, e, ne, sizeof(*e), psimp__mesh_cmp_edge, NULL)) != PSIMP_OK) return r;
    for (i = 0; i < ne; i += 2)
        if (i + 1 >= ne || e[i].key != e[i + 1].key || e[i].dir == e[i + 1].dir ||
            (i + 2 < ne && e[i + 2].key == e[i].key)) { *closed = 0; break; }
    return PSIMP_OK;
}

/* One Building object: faces list[0..n); vertex ids renumbered in order of first use. */
static psimp_result psimp__cj_building(psimp__cj_out *o, const psimp_mesh *m, const char *prefix, psimp_index b,
                                       const psimp_index *list, size_t n, psimp__mesh_edge *e, void *ctx,
                                       psimp_index *vmap, psimp_index *order, size_t *used, int first)
{
    static const char *const sem[4] = {"null", "0", "1", "2"};
    size_t i, k;
    int closed;
    psimp_result r = psimp__cj_closed(m, list, n, e, ctx, &closed);
    if (r != PSIMP_OK) return r;
    psimp__cj_puts(o, first ? "\n" : ",\n");
    psimp__cj_puts(o, "\"");
    psimp__cj_puts(o, prefix);
    psimp__cj_int(o, (long long)b);
    psimp__cj_puts(o, "\":{\"type\":\"Building\",\"geometry\":[{\"type\":\"");
    psimp__cj_puts(o, closed ? "Solid" : "MultiSurface");
    psimp__cj_puts(o, "\",\"lod\":\"2.2\",\"boundaries\":[");
    if (closed) psimp__cj_puts(o, "[");
    for (i = 0; i < n; ++i) {
        size_t s = m->face_offsets[list[i]], c = m->face_offsets[list[i] + 1] - s;
        psimp__cj_puts(o, i ? ",[[" : "[[");
        for (k = 0; k < c; ++k) {
            psimp_index v = m->face_indices[s + k];
            if (vmap[v] == PSIMP_NONE) { vmap[v] = (psimp_index)*used; order[(*used)++] = v; }
            if (k) psimp__cj_puts(o, ",");
            psimp__cj_int(o, (long long)vmap[v]);
        }
        psimp__cj_puts(o, "]]");
    }
    if (closed) psimp__cj_puts(o, "]");
    psimp__cj_puts(o, "],\"semantics\":{\"surfaces\":[{\"type\":\"RoofSurface\"},{\"type\":\"WallSurface\"},"
                      "{\"type\":\"GroundSurface\"}],\"values\":[");
    if (closed) psimp__cj_puts(o, "[");
    for (i = 0; i < n; ++i) {
        int kind = psimp__mesh_kind(m, list[i]);
        if (i) psimp__cj_puts(o, ",");
        psimp__cj_puts(o, sem[kind >= 0 && kind <= 3 ? kind : 0]);
    }
    psimp__cj_puts(o, closed ? "]]}}]}" : "]}}]}");
    return PSIMP_OK;
}

/* "vertices", "transform" and "metadata": integers relative to the floor of the minimum. */
static psimp_result psimp__cj_tail(psimp__cj_out *o, const psimp_mesh *m, const psimp_cityjson_options *opt,
                                   const psimp_index *order, size_t used, int decimals)
{
    double lo[3] = {0.0, 0.0, 0.0}, mult = 1.0;
    size_t i;
    int k;
    for (k = 0; k < decimals; ++k) mult *= 10.0;
    for (i = 0; i < used; ++i)
        for (k = 0; k < 3; ++k) {
            double x = m->positions[3 * (size_t)order[i] + (size_t)k];
            if (i == 0 || x < lo[k]) lo[k] = x;
        }
    for (k = 0; k < 3; ++k) lo[k] = floor(lo[k]);
    psimp__cj_puts(o, "\n},\"vertices\":[");
    for (i = 0; i < used; ++i) {
        psimp__cj_puts(o, i ? ",[" : "\n[");
        for (k = 0; k < 3; ++k) {
            double q = (m->positions[3 * (size_t)order[i] + (size_t)k] - lo[k]) * mult;
            if (!(fabs(q) < 9e15)) return PSIMP_ERR_TOO_LARGE;
            if (k) psimp__cj_puts(o, ",");
            psimp__cj_int(o, (long long)floor(q + 0.5));
        }
        psimp__cj_puts(o, "]");
    }
    psimp__cj_puts(o, "],\n\"transform\":{\"scale\":[");
    for (k = 0; k < 3; ++k) {
        int d;
        if (k) psimp__cj_puts(o, ",");
        if (decimals == 0) { psimp__cj_puts(o, "1"); continue; }
        psimp__cj_puts(o, "0.");
        for (d = 1; d < decimals; ++d) psimp__cj_puts(o, "0");
        psimp__cj_puts(o, "1");
    }
    psimp__cj_puts(o, "],\"translate\":[");
    for (k = 0; k < 3; ++k) {
        if (k) psimp__cj_puts(o, ",");
        psimp__cj_int(o, (long long)lo[k]);
    }
    psimp__cj_puts(o, "]}");
    if (opt && opt->reference_system) {
        psimp__cj_puts(o, ",\n\"metadata\":{\"referenceSystem\":");
        psimp__cj_string(o, opt->reference_system);
        psimp__cj_puts(o, "}");
    }
    psimp__cj_puts(o, "\n}\n");
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_cityjson_write(const psimp_mesh *m, const psimp_cityjson_options *opt,
                                            psimp_mesh_write_fn write, void *user)
{
    void *ctx = opt ? opt->alloc_ctx : NULL;
    int decimals = (opt && opt->decimals > 0) ? opt->decimals : 3;
    const char *prefix = (opt && opt->id_prefix) ? opt->id_prefix : "building_";
    size_t f, i, B = 0, N, used = 0, nb = 0;
    psimp_index *boff = NULL, *list = NULL, *vmap = NULL, *order = NULL, *fill = NULL;
    psimp__mesh_edge *e = NULL;
    psimp__cj_out *o = NULL;
    psimp_result r = PSIMP_OK;
    if (!m || !write || decimals > 9 || (m->face_count && !m->face_offsets)) return PSIMP_ERR_INVALID_ARGUMENT;
    N = m->face_count ? m->face_offsets[m->face_count] : 0;
    if ((N && !m->face_indices) || (m->vertex_count && !m->positions)) return PSIMP_ERR_INVALID_ARGUMENT;
    for (i = 0; i < N; ++i)
        if (m->face_indices[i] >= m->vertex_count) return PSIMP_ERR_INVALID_ARGUMENT;
    for (i = 0; i < 3 * m->vertex_count; ++i)
        if (!psimp__isfinite(m->positions[i])) return PSIMP_ERR_NONFINITE;
    for (f = 0; f < m->face_count; ++f) {
        psimp_index b = psimp__mesh_building(m, f);
        if (m->face_offsets[f + 1] < m->face_offsets[f] || m->face_offsets[f + 1] > N) return PSIMP_ERR_INVALID_ARGUMENT;
        if (b != PSIMP_NONE && (size_t)b + 1 > B) B = (size_t)b + 1;
    }
    if (B >= PSIMP_NONE) return PSIMP_ERR_TOO_LARGE;
    boff = PSIMP__CAST(psimp_index *, psimp__calloc_array(ctx, B + 1, sizeof(psimp_index)));
    fill = PSIMP__CAST(psimp_index *, psimp__calloc_array(ctx, B + 1, sizeof(psimp_index)));
    list = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, m->face_count + 1, sizeof(psimp_index)));
    vmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, m->vertex_count + 1, sizeof(psimp_index)));
    order = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, m->vertex_count + 1, sizeof(psimp_index)));
    e = PSIMP__CAST(psimp__mesh_edge *, psimp__alloc_array(ctx, N + 1, sizeof(*e)));
    o = PSIMP__CAST(psimp__cj_out *, psimp__alloc(ctx, sizeof(*o)));
    if (!boff || !fill || !list || !vmap || !order || !e || !o) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    o->write = write; o->user = user; o->n = 0; o->failed = 0;
    for (f = 0; f < m->face_count; ++f) { psimp_index b = psimp__mesh_building(m, f); if (b != PSIMP_NONE) boff[b + 1]++; }
    for (i = 0; i < B; ++i) boff[i + 1] += boff[i];
    for (f = 0; f < m->face_count; ++f) {
        psimp_index b = psimp__mesh_building(m, f);
        if (b != PSIMP_NONE) list[boff[b] + fill[b]++] = (psimp_index)f;
    }
    for (i = 0; i < m->vertex_count; ++i) vmap[i] = PSIMP_NONE;
    psimp__cj_puts(o, "{\"type\":\"CityJSON\",\"version\":\"2.0\",\"CityObjects\":{");
    for (i = 0; i < B && r == PSIMP_OK; ++i) {
        if (boff[i + 1] == boff[i]) continue;
        r = psimp__cj_building(o, m, prefix, (psimp_index)i, list + boff[i], boff[i + 1] - boff[i], e, ctx, vmap,
                               order, &used, nb++ == 0);
        if (o->failed) r = PSIMP_ERR_IO;
    }
    if (r == PSIMP_OK) r = psimp__cj_tail(o, m, opt, order, used, decimals);
    if (r == PSIMP_OK) { psimp__cj_flush(o); if (o->failed) r = PSIMP_ERR_IO; }
done:
    psimp__free(ctx, boff, (B + 1) * sizeof(psimp_index));
    psimp__free(ctx, fill, (B + 1) * sizeof(psimp_index));
    psimp__free(ctx, list, (m->face_count + 1) * sizeof(psimp_index));
    psimp__free(ctx, vmap, (m->vertex_count + 1) * sizeof(psimp_index));
    psimp__free(ctx, order, (m->vertex_count + 1) * sizeof(psimp_index));
    psimp__free(ctx, e, (N + 1) * sizeof(*e));
    psimp__free(ctx, o, sizeof(*o));
    return r;
}

#ifndef POLYSIMP_NO_STDIO
static int psimp__cj_file_write(void *user, const void *data, size_t size)
{
    return fwrite(data, 1, size, (FILE *)user) == size ? 0 : 1;
}
PSIMP_API psimp_result psimp_cityjson_save(const char *path, const psimp_mesh *mesh, const psimp_cityjson_options *opt)
{
    FILE *f;
    psimp_result r;
    if (!path || !mesh) return PSIMP_ERR_INVALID_ARGUMENT;
    f = fopen(path, "wb");
    if (!f) return PSIMP_ERR_IO;
    r = psimp_cityjson_write(mesh, opt, psimp__cj_file_write, f);
    if (fclose(f) != 0 && r == PSIMP_OK) r = PSIMP_ERR_IO;
    return r;
}
#endif
