/* =========================================================================
 * >>partition   The partition structure, its frame and its validator     [impl]
 * ========================================================================= */

PSIMP_API void psimp_partition_free(psimp_partition *p)
{
    void *ctx;
    if (!p) return;
    ctx = p->alloc_ctx;
    psimp__free(ctx, p->lines, p->line_count * sizeof(*p->lines));
    psimp__free(ctx, p->vertices, p->vertex_count * sizeof(*p->vertices));
    psimp__free(ctx, p->halfedges, p->halfedge_count * sizeof(*p->halfedges));
    psimp__free(ctx, p->faces, p->face_count * sizeof(*p->faces));
    psimp__free(ctx, p->segments, p->segment_count * sizeof(*p->segments));
    psimp__free(ctx, p->line_segments, p->line_segment_count * sizeof(*p->line_segments));
    memset(p, 0, sizeof(*p));
    p->alloc_ctx = ctx;
}

/* Copies n elements of `elem` bytes into a new block; *out stays NULL when n == 0. */
static psimp_result psimp__partition_dup(void *ctx, const void *src, size_t n, size_t elem, void **out)
{
    *out = NULL;
    if (n == 0) return PSIMP_OK;
    if (!src) return PSIMP_ERR_INVALID_ARGUMENT;
    *out = psimp__alloc_array(ctx, n, elem);
    if (!*out) return PSIMP_ERR_OUT_OF_MEMORY;
    memcpy(*out, src, n * elem);
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_partition_copy(const psimp_partition *p, psimp_partition *out)
{
    psimp_result r = PSIMP_OK;
    void *ctx;
    void *blocks[6];
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    ctx = p->alloc_ctx;
    memset(blocks, 0, sizeof(blocks));
    *out = *p;
    out->lines = NULL; out->vertices = NULL; out->halfedges = NULL;
    out->faces = NULL; out->segments = NULL; out->line_segments = NULL;
    if ((r = psimp__partition_dup(ctx, p->lines, p->line_count, sizeof(*p->lines), &blocks[0])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->vertices, p->vertex_count, sizeof(*p->vertices), &blocks[1])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->halfedges, p->halfedge_count, sizeof(*p->halfedges), &blocks[2])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->faces, p->face_count, sizeof(*p->faces), &blocks[3])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->segments, p->segment_count, sizeof(*p->segments), &blocks[4])) != PSIMP_OK ||
        (r = psimp__partition_dup(ctx, p->line_segments, p->line_segment_count, sizeof(*p->line_segments), &blocks[5])) != PSIMP_OK) {
        psimp__free(ctx, blocks[0], p->line_count * sizeof(*p->lines));
        psimp__free(ctx, blocks[1], p->vertex_count * sizeof(*p->vertices));
        psimp__free(ctx, blocks[2], p->halfedge_count * sizeof(*p->halfedges));
        psimp__free(ctx, blocks[3], p->face_count * sizeof(*p->faces));
        psimp__free(ctx, blocks[4], p->segment_count * sizeof(*p->segments));
        psimp__free(ctx, blocks[5], p->line_segment_count * sizeof(*p->line_segments));
        memset(out, 0, sizeof(*out));
        return r;
    }
    out->lines = PSIMP__CAST(psimp_partition_line *, blocks[0]);
    out->vertices = PSIMP__CAST(psimp_partition_vertex *, blocks[1]);
    out->halfedges = PSIMP__CAST(psimp_partition_halfedge *, blocks[2]);
    out->faces = PSIMP__CAST(psimp_partition_face *, blocks[3]);
    out->segments = PSIMP__CAST(psimp_segment2 *, blocks[4]);
    out->line_segments = PSIMP__CAST(psimp_index *, blocks[5]);
    return PSIMP_OK;
}

PSIMP_API size_t psimp_partition_edge_count(const psimp_partition *p)
{
    size_t h, n = 0;
    if (!p) return 0;
    for (h = 0; h < p->halfedge_count; ++h)
        if (p->halfedges[h].twin == PSIMP_NONE || p->halfedges[h].twin > h) ++n;
    return n;
}

PSIMP_API psimp_vec2 psimp_partition_vertex_world(const psimp_partition *p, psimp_index v)
{
    psimp_vec2 q;
    q.x = p->vertices[v].x;
    q.y = p->vertices[v].y;
    return psimp_frame_to_world(&p->frame, q);
}

/* The half-edge after h in its face. */
static psimp_index psimp__partition_next(const psimp_partition *p, psimp_index h)
{
    const psimp_partition_face *f = &p->faces[p->halfedges[h].face];
    return (h + 1 < f->first + f->count) ? h + 1 : f->first;
}

static double psimp__partition_face_area_normalized(const psimp_partition *p, psimp_index f)
{
    /* relative to the first vertex: tiny faces far from the origin keep their sign */
    const psimp_partition_face *fc = &p->faces[f];
    const psimp_partition_vertex *o = &p->vertices[p->halfedges[fc->first].origin];
    double a = 0.0;
    psimp_index k;
    for (k = 1; k + 1 < fc->count; ++k) {
        const psimp_partition_vertex *u = &p->vertices[p->halfedges[fc->first + k].origin];
        const psimp_partition_vertex *w = &p->vertices[p->halfedges[fc->first + k + 1].origin];
        a += (u->x - o->x) * (w->y - o->y) - (w->x - o->x) * (u->y - o->y);
    }
    return 0.5 * a;
}

PSIMP_API double psimp_partition_face_area(const psimp_partition *p, psimp_index f)
{
    return psimp__partition_face_area_normalized(p, f) * p->frame.scale * p->frame.scale;
}

static int psimp__partition_cmp_u64(const void *a, const void *b, void *ctx)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    (void)ctx;
    return (x > y) - (x < y);
}

/* Sorted, unique (vertex << 32 | line) incidences: every line that has an edge ending at the
 * vertex. A vertex's lines are a contiguous run. */
static psimp_result psimp__partition_incidences(const psimp_partition *p, uint64_t **out, size_t *out_count)
{
    size_t h, n = 0, m, i;
    uint64_t *a;
    psimp_result r;
    *out = NULL;
    *out_count = 0;
    if (!psimp__size_mul(p->halfedge_count, 2, &m)) return PSIMP_ERR_TOO_LARGE;
    if (m == 0) return PSIMP_OK;
    a = PSIMP__CAST(uint64_t *, psimp__alloc_array(p->alloc_ctx, m, sizeof(uint64_t)));
    if (!a) return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < p->halfedge_count; ++h) {
        uint64_t line = p->halfedges[h].line;
        a[n++] = ((uint64_t)p->halfedges[h].origin << 32) | line;
        a[n++] = ((uint64_t)p->halfedges[psimp__partition_next(p, (psimp_index)h)].origin << 32) | line;
    }
    r = psimp__sort(p->alloc_ctx, a, n, sizeof(uint64_t), psimp__partition_cmp_u64, NULL);
    if (r != PSIMP_OK) { psimp__free(p->alloc_ctx, a, m * sizeof(uint64_t)); return r; }
    for (i = 0, m = 0; i < n; ++i)
        if (m == 0 || a[i] != a[m - 1]) a[m++] = a[i];
    *out = a;
    *out_count = m;
    return PSIMP_OK;
}

/* Sorted (line_i << 32 | line_j), i < j, for every pair of lines meeting at a vertex; the same
 * pair twice means two lines share two vertices. Free with *out_cap elements. */
static psimp_result psimp__partition_line_pairs(const psimp_partition *p, const uint64_t *inc, size_t n,
                                                uint64_t **out, size_t *out_count, size_t *out_cap)
{
    size_t i, j, k, l, count = 0, cap = 0;
    uint64_t *pairs = NULL;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < n && r == PSIMP_OK; i = j) {
        for (j = i + 1; j < n && (inc[j] >> 32) == (inc[i] >> 32); ++j) {}
        for (k = i; k < j && r == PSIMP_OK; ++k)
            for (l = k + 1; l < j; ++l) {
                if ((r = PSIMP__GROW(p->alloc_ctx, pairs, cap, count + 1)) != PSIMP_OK) break;
                pairs[count++] = ((inc[k] & 0xFFFFFFFFu) << 32) | (inc[l] & 0xFFFFFFFFu);
            }
    }
    if (r == PSIMP_OK)
        r = psimp__sort(p->alloc_ctx, pairs, count, sizeof(uint64_t), psimp__partition_cmp_u64, NULL);
    if (r != PSIMP_OK) {
        psimp__free(p->alloc_ctx, pairs, cap * sizeof(uint64_t));
        pairs = NULL;
        count = cap = 0;
    }
    *out = pairs;
    *out_count = count;
    *out_cap = cap;
    return r;
}

/* Box lines are scaffolding, not scene structure: pairs involving one are not counted. */
PSIMP_API size_t psimp_partition_count_orthogonal(const psimp_partition *p, double tol_degrees)
{
    uint64_t *inc = NULL, *pairs = NULL;
    size_t n_inc = 0, n_pairs = 0, cap_pairs = 0, i, count = 0;
    double s = sin(tol_degrees * 3.14159265358979323846 / 180.0);
    if (!p || p->halfedge_count == 0) return 0;
    if (psimp__partition_incidences(p, &inc, &n_inc) != PSIMP_OK) return 0;
    if (psimp__partition_line_pairs(p, inc, n_inc, &pairs, &n_pairs, &cap_pairs) == PSIMP_OK) {
        for (i = 0; i < n_pairs; ++i) {
            psimp_index a = (psimp_index)(pairs[i] >> 32), b = (psimp_index)(pairs[i] & 0xFFFFFFFFu);
            if (i > 0 && pairs[i] == pairs[i - 1]) continue;
            if (p->lines[a].is_boundary || p->lines[b].is_boundary) continue;
            if (fabs(psimp_line2_dot2d(p->lines[a].line, p->lines[b].line)) <= s) ++count;
        }
    }
    psimp__free(p->alloc_ctx, pairs, cap_pairs * sizeof(uint64_t));
    psimp__free(p->alloc_ctx, inc, p->halfedge_count * 2 * sizeof(uint64_t));
    return count;
}

PSIMP_API void psimp_partition_free_array(const psimp_partition *p, void *array, size_t bytes)
{
    psimp__free(p ? p->alloc_ctx : NULL, array, bytes);
}

PSIMP_API psimp_result psimp_partition_edges_world(const psimp_partition *p, psimp_segment2 **out_segments,
                                                   size_t *out_count)
{
    size_t h, n, k = 0;
    psimp_segment2 *s;
    if (!out_segments || !out_count) return PSIMP_ERR_INVALID_ARGUMENT;
    *out_segments = NULL;
    *out_count = 0;
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    n = psimp_partition_edge_count(p);
    if (n == 0) return PSIMP_OK;
    s = PSIMP__CAST(psimp_segment2 *, psimp__alloc_array(p->alloc_ctx, n, sizeof(psimp_segment2)));
    if (!s) return PSIMP_ERR_OUT_OF_MEMORY;
    for (h = 0; h < p->halfedge_count; ++h) {
        psimp_vec2 a, b;
        if (p->halfedges[h].twin != PSIMP_NONE && p->halfedges[h].twin < h) continue;
        a = psimp_partition_vertex_world(p, p->halfedges[h].origin);
        b = psimp_partition_vertex_world(p, p->halfedges[psimp__partition_next(p, (psimp_index)h)].origin);
        s[k].x0 = a.x; s[k].y0 = a.y; s[k].x1 = b.x; s[k].y1 = b.y;
        ++k;
    }
    *out_segments = s;
    *out_count = k;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_partition_to_mesh(const psimp_partition *p, double z, psimp_mesh *out)
{
    size_t v, h;
    void *ctx;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    ctx = p->alloc_ctx;
    out->alloc_ctx = ctx;
    out->positions = PSIMP__CAST(double *, psimp__alloc_array(ctx, p->vertex_count, 3 * sizeof(double)));
    out->face_offsets = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, p->face_count + 1, sizeof(psimp_index)));
    out->face_indices = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, p->halfedge_count, sizeof(psimp_index)));
    if ((p->vertex_count && !out->positions) || !out->face_offsets || (p->halfedge_count && !out->face_indices)) {
        psimp__free(ctx, out->positions, p->vertex_count * 3 * sizeof(double));
        psimp__free(ctx, out->face_offsets, (p->face_count + 1) * sizeof(psimp_index));
        psimp__free(ctx, out->face_indices, p->halfedge_count * sizeof(psimp_index));
        memset(out, 0, sizeof(*out));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    out->vertex_count = p->vertex_count;
    out->face_count = p->face_count;
    for (v = 0; v < p->vertex_count; ++v) {
        psimp_vec2 w = psimp_partition_vertex_world(p, (psimp_index)v);
        out->positions[3 * v] = w.x;
        out->positions[3 * v + 1] = w.y;
        out->positions[3 * v + 2] = z;
    }
    for (v = 0, h = 0; v < p->face_count; ++v) {
        psimp_index k;
        out->face_offsets[v] = (psimp_index)h;
        for (k = 0; k < p->faces[v].count; ++k) out->face_indices[h++] = p->halfedges[p->faces[v].first + k].origin;
    }
    out->face_offsets[p->face_count] = (psimp_index)h;
    return PSIMP_OK;
}

/* ---- validator ---------------------------------------------------------- */

#define PSIMP__CHECK_FAIL(...) do { \
        if (diag) { snprintf(diag->message, sizeof(diag->message), __VA_ARGS__); } \
        r = PSIMP_ERR_INTERNAL; goto done; } while (0)

#ifdef POLYSIMP_NO_STDIO
#undef PSIMP__CHECK_FAIL
#define PSIMP__CHECK_FAIL(...) do { psimp__diag_set(diag, 0, 0, "partition invariant violated"); \
        r = PSIMP_ERR_INTERNAL; goto done; } while (0)
#endif

/* Indices, lines and vertices: everything the geometric checks below rely on. */
static psimp_result psimp__partition_check_indices(const psimp_partition *p, double tol, psimp_diag *diag)
{
    psimp_result r = PSIMP_OK;
    size_t i, total = 0;
    if ((p->line_count && !p->lines) || (p->vertex_count && !p->vertices) ||
        (p->halfedge_count && !p->halfedges) || (p->face_count && !p->faces) ||
        (p->segment_count && !p->segments) || (p->line_segment_count && !p->line_segments))
        PSIMP__CHECK_FAIL("an array is NULL with a non-zero count");
    if (p->line_count >= PSIMP_NONE || p->vertex_count >= PSIMP_NONE || p->halfedge_count >= PSIMP_NONE ||
        p->face_count >= PSIMP_NONE)
        PSIMP__CHECK_FAIL("more elements than 32-bit indices can address");
    if (!(p->frame.scale > 0.0) || !psimp__isfinite(p->frame.scale) || !psimp__isfinite(p->frame.cx) ||
        !psimp__isfinite(p->frame.cy))
        PSIMP__CHECK_FAIL("frame is not a finite similarity");
    for (i = 0; i < p->line_count; ++i) {
        const psimp_partition_line *l = &p->lines[i];
        double n2 = l->line.a * l->line.a + l->line.b * l->line.b;
        if (!psimp__isfinite(l->line.c) || !(fabs(n2 - 1.0) <= 1e-9))
            PSIMP__CHECK_FAIL("line %lu is not finite and normalized (a^2 + b^2 = %.17g)", (unsigned long)i, n2);
        if ((size_t)l->segment_first + l->segment_count > p->line_segment_count)
            PSIMP__CHECK_FAIL("line %lu: segment range out of bounds", (unsigned long)i);
    }
    for (i = 0; i < p->line_segment_count; ++i)
        if (p->line_segments[i] >= p->segment_count)
            PSIMP__CHECK_FAIL("line_segments[%lu] names segment %lu of %lu", (unsigned long)i,
                              (unsigned long)p->line_segments[i], (unsigned long)p->segment_count);
    for (i = 0; i < p->vertex_count; ++i) {
        const psimp_partition_vertex *v = &p->vertices[i];
        psimp_vec2 q;
        if (!psimp__isfinite(v->x) || !psimp__isfinite(v->y))
            PSIMP__CHECK_FAIL("vertex %lu is not finite", (unsigned long)i);
        if (v->line0 >= p->line_count || v->line1 >= p->line_count || v->line0 == v->line1)
            PSIMP__CHECK_FAIL("vertex %lu: defining lines %lu, %lu invalid", (unsigned long)i,
                              (unsigned long)v->line0, (unsigned long)v->line1);
        q.x = v->x; q.y = v->y;
        if (!(fabs(psimp_line2_distance(p->lines[v->line0].line, q)) <= tol) ||
            !(fabs(psimp_line2_distance(p->lines[v->line1].line, q)) <= tol))
            PSIMP__CHECK_FAIL("vertex %lu is not on both its lines (%.3g, %.3g)", (unsigned long)i,
                              psimp_line2_distance(p->lines[v->line0].line, q),
                              psimp_line2_distance(p->lines[v->line1].line, q));
    }
    for (i = 0; i < p->face_count; ++i) {
        const psimp_partition_face *f = &p->faces[i];
        size_t k;
        if (f->count < 3 || (size_t)f->first + f->count > p->halfedge_count)
            PSIMP__CHECK_FAIL("face %lu: half-edge range [%lu, +%lu) invalid", (unsigned long)i,
                              (unsigned long)f->first, (unsigned long)f->count);
        for (k = f->first; k < (size_t)f->first + f->count; ++k)
            if (p->halfedges[k].face != i)
                PSIMP__CHECK_FAIL("half-edge %lu in face %lu says face %lu", (unsigned long)k,
                                  (unsigned long)i, (unsigned long)p->halfedges[k].face);
        total += f->count;
    }
    if (total != p->halfedge_count)
        PSIMP__CHECK_FAIL("faces hold %lu half-edges, the partition %lu", (unsigned long)total,
                          (unsigned long)p->halfedge_count);
    for (i = 0; i < p->halfedge_count; ++i) {
        const psimp_partition_halfedge *h = &p->halfedges[i];
        if (h->origin >= p->vertex_count || h->line >= p->line_count ||
            (h->twin != PSIMP_NONE && h->twin >= p->halfedge_count))
            PSIMP__CHECK_FAIL("half-edge %lu has an index out of range", (unsigned long)i);
    }
done:
    return r;
}

/* Per half-edge: on its line, twin consistent, convex counter-clockwise turn; per vertex the sum
 * of face angles (2 pi inside, pi on the box, pi/2 at corners). */
static psimp_result psimp__partition_check_geometry(const psimp_partition *p, double tol, psimp_diag *diag)
{
    psimp_result r = PSIMP_OK;
    double *angle = NULL, *slack = NULL;
    unsigned char *on_box = NULL;
    size_t i, f;
    const double two_pi = 6.28318530717958647692;
    angle = PSIMP__CAST(double *, psimp__calloc_array(p->alloc_ctx, p->vertex_count, sizeof(double)));
    slack = PSIMP__CAST(double *, psimp__calloc_array(p->alloc_ctx, p->vertex_count, sizeof(double)));
    on_box = PSIMP__CAST(unsigned char *, psimp__calloc_array(p->alloc_ctx, p->vertex_count, 1));
    if (p->vertex_count && (!angle || !slack || !on_box)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (f = 0; f < p->face_count; ++f) {
        const psimp_partition_face *fc = &p->faces[f];
        psimp_index k;
        double area = psimp__partition_face_area_normalized(p, (psimp_index)f);
        if (!(area > 0.0)) PSIMP__CHECK_FAIL("face %lu is not counter-clockwise (area %.3g)", (unsigned long)f, area);
        for (k = 0; k < fc->count; ++k) {
            psimp_index h = fc->first + k, hn = fc->first + (k + 1) % fc->count;
            psimp_index hp = fc->first + (k + fc->count - 1) % fc->count;
            const psimp_partition_halfedge *e = &p->halfedges[h];
            const psimp_partition_vertex *o = &p->vertices[e->origin];
            const psimp_partition_vertex *d = &p->vertices[p->halfedges[hn].origin];
            const psimp_partition_vertex *q = &p->vertices[p->halfedges[hp].origin];
            psimp_line2 L = p->lines[e->line].line;
            double ox = d->x - o->x, oy = d->y - o->y, ix = q->x - o->x, iy = q->y - o->y, cr, dt, len, a, tol_a;
            psimp_vec2 po, pd;
            po.x = o->x; po.y = o->y; pd.x = d->x; pd.y = d->y;
            len = sqrt(ox * ox + oy * oy);
            if (e->origin == p->halfedges[hn].origin || !(len > 0.0))
                PSIMP__CHECK_FAIL("half-edge %lu (face %lu) has zero length", (unsigned long)h, (unsigned long)f);
            if (!(fabs(psimp_line2_distance(L, po)) <= tol) || !(fabs(psimp_line2_distance(L, pd)) <= tol))
                PSIMP__CHECK_FAIL("half-edge %lu is not on its line %lu", (unsigned long)h, (unsigned long)e->line);
            if (e->twin == PSIMP_NONE) {
                if (!p->lines[e->line].is_boundary)
                    PSIMP__CHECK_FAIL("half-edge %lu has no twin but is not on the box", (unsigned long)h);
                on_box[e->origin] = 1;
                on_box[p->halfedges[hn].origin] = 1;
            } else {
                const psimp_partition_halfedge *t = &p->halfedges[e->twin];
                if (t->twin != h || t->line != e->line || t->origin != p->halfedges[hn].origin ||
                    p->halfedges[psimp__partition_next(p, e->twin)].origin != e->origin)
                    PSIMP__CHECK_FAIL("half-edge %lu and its twin %lu disagree", (unsigned long)h,
                                      (unsigned long)e->twin);
            }
            /* interior angle at o, from the outgoing edge counter-clockwise to the incoming one */
            cr = ox * iy - oy * ix;
            dt = ox * ix + oy * iy;
            a = atan2(cr, dt);
            if (a < 0.0) a += two_pi;
            /* coordinates carry ~1e-16 of error: on an edge of length l that is 1e-16 / l of angle */
            tol_a = 1e-9 + 1e-15 / len + 1e-15 / sqrt(ix * ix + iy * iy);
            slack[e->origin] += tol_a;
            if (!(a <= 3.14159265358979323846 + tol_a) || !(a > 0.0))
                PSIMP__CHECK_FAIL("face %lu is not convex at vertex %lu (angle %.17g)", (unsigned long)f,
                                  (unsigned long)e->origin, a);
            angle[e->origin] += a;
        }
    }
    for (i = 0; i < p->vertex_count; ++i) {
        double want = on_box[i] ? 3.14159265358979323846 : two_pi;
        if (on_box[i] && p->lines[p->vertices[i].line0].is_boundary && p->lines[p->vertices[i].line1].is_boundary)
            want = 0.5 * 3.14159265358979323846;
        if (!(fabs(angle[i] - want) <= 1e-6 + slack[i]))
            PSIMP__CHECK_FAIL("faces around vertex %lu cover %.17g rad, not %.17g: faces overlap or leave a gap",
                              (unsigned long)i, angle[i], want);
    }
done:
    psimp__free(p->alloc_ctx, angle, p->vertex_count * sizeof(double));
    psimp__free(p->alloc_ctx, slack, p->vertex_count * sizeof(double));
    psimp__free(p->alloc_ctx, on_box, p->vertex_count);
    return r;
}

/* Combinatorial invariants: the tiling of the box, Euler, lines sharing vertices, edges
 * sharing vertex pairs. */
static psimp_result psimp__partition_check_combinatorics(const psimp_partition *p, psimp_diag *diag)
{
    psimp_result r = PSIMP_OK;
    uint64_t *inc = NULL, *pairs = NULL, *ends = NULL;
    size_t n_inc = 0, n_pairs = 0, cap_pairs = 0, i, e, j;
    double sum = 0.0, box_area, bw, bh;
    long euler;
    for (i = 0; i < p->face_count; ++i) sum += psimp__partition_face_area_normalized(p, (psimp_index)i);
    bw = (p->box[2] - p->box[0]) / p->frame.scale;
    bh = (p->box[3] - p->box[1]) / p->frame.scale;
    box_area = bw * bh;
    if (!(fabs(sum - box_area) <= 1e-9 * box_area))
        PSIMP__CHECK_FAIL("faces cover %.17g of a box of area %.17g", sum, box_area);
    e = psimp_partition_edge_count(p);
    euler = (long)p->vertex_count - (long)e + (long)p->face_count;
    if (euler != 1)
        PSIMP__CHECK_FAIL("Euler: V - E + F = %lu - %lu + %lu = %ld, not 1", (unsigned long)p->vertex_count,
                          (unsigned long)e, (unsigned long)p->face_count, euler);
    if ((r = psimp__partition_incidences(p, &inc, &n_inc)) != PSIMP_OK) goto done;
    /* every vertex is used, and its defining lines are among its lines */
    for (i = 0, j = 0; i < p->vertex_count; ++i) {
        int has0 = 0, has1 = 0;
        for (; j < n_inc && (inc[j] >> 32) == i; ++j) {
            psimp_index l = (psimp_index)(inc[j] & 0xFFFFFFFFu);
            has0 |= l == p->vertices[i].line0;
            has1 |= l == p->vertices[i].line1;
        }
        if (!has0 || !has1)
            PSIMP__CHECK_FAIL("vertex %lu: no edge on one of its defining lines (or isolated)", (unsigned long)i);
    }
    if ((r = psimp__partition_line_pairs(p, inc, n_inc, &pairs, &n_pairs, &cap_pairs)) != PSIMP_OK) goto done;
    for (i = 1; i < n_pairs; ++i)
        if (pairs[i] == pairs[i - 1])
            PSIMP__CHECK_FAIL("lines %lu and %lu share more than one vertex", (unsigned long)(pairs[i] >> 32),
                              (unsigned long)(pairs[i] & 0xFFFFFFFFu));
    ends = PSIMP__CAST(uint64_t *, psimp__alloc_array(p->alloc_ctx, p->halfedge_count, sizeof(uint64_t)));
    if (p->halfedge_count && !ends) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < p->halfedge_count; ++i)
        ends[i] = ((uint64_t)p->halfedges[i].origin << 32) |
                  p->halfedges[psimp__partition_next(p, (psimp_index)i)].origin;
    if ((r = psimp__sort(p->alloc_ctx, ends, p->halfedge_count, sizeof(uint64_t), psimp__partition_cmp_u64, NULL)) != PSIMP_OK)
        goto done;
    for (i = 1; i < p->halfedge_count; ++i)
        if (ends[i] == ends[i - 1])
            PSIMP__CHECK_FAIL("vertices %lu and %lu share more than one edge", (unsigned long)(ends[i] >> 32),
                              (unsigned long)(ends[i] & 0xFFFFFFFFu));
done:
    psimp__free(p->alloc_ctx, ends, p->halfedge_count * sizeof(uint64_t));
    psimp__free(p->alloc_ctx, pairs, cap_pairs * sizeof(uint64_t));
    psimp__free(p->alloc_ctx, inc, p->halfedge_count * 2 * sizeof(uint64_t));
    return r;
}
#undef PSIMP__CHECK_FAIL

PSIMP_API psimp_result psimp_partition_check(const psimp_partition *p, double tolerance, psimp_diag *diag)
{
    psimp_result r;
    if (diag) memset(diag, 0, sizeof(*diag));
    if (!p || tolerance < 0.0) return PSIMP_ERR_INVALID_ARGUMENT;
    if (tolerance == 0.0) tolerance = 1e-7;
    if (p->face_count == 0 && p->halfedge_count == 0 && p->vertex_count == 0) {
        psimp__diag_set(diag, 0, 0, "the partition is empty: it has no faces");
        return PSIMP_ERR_INTERNAL;
    }
    if ((r = psimp__partition_check_indices(p, tolerance, diag)) != PSIMP_OK) return r;
    if ((r = psimp__partition_check_geometry(p, tolerance, diag)) != PSIMP_OK) return r;
    return psimp__partition_check_combinatorics(p, diag);
}
