/* =========================================================================
 * >>svg   SVG pictures of partitions and meshes (paper figures 1, 6, 7)   [impl]
 * =========================================================================
 * Output is buffered in the caller's psimp_svg_writer (no allocation) and flushed through the
 * callback; the first failure sticks (PSIMP_ERR_IO) and later output is dropped. Everything that
 * can fail otherwise (validation, allocation) happens before a picture writes its first byte, so
 * a failed panel leaves the document well formed. Numbers: own fixed-point formatter, round half
 * up on |v|, trailing zeros dropped, never "-0", non-finite written as 0 (inputs are checked
 * first, so that only guards the layout arithmetic). Pairs of lines at a vertex are the distinct
 * lines of the half-edges that start or end there (and its two defining lines), box sides left
 * out as in psimp_partition_count_orthogonal: the box is not data. */

#define PSIMP__SVG_PI 3.14159265358979323846

/* ---- output primitives ---- */

static void psimp__svg_flush(psimp_svg_writer *w)
{
    if (w->status == PSIMP_OK && w->used > 0 && w->write(w->user, w->buf, w->used) != 0)
        w->status = PSIMP_ERR_IO;
    w->used = 0;
}

static void psimp__svg_put(psimp_svg_writer *w, const char *s, size_t n)
{
    while (n > 0 && w->status == PSIMP_OK) {
        size_t room = sizeof(w->buf) - w->used, k = n < room ? n : room;
        memcpy(w->buf + w->used, s, k);
        w->used += k; s += k; n -= k;
        if (w->used == sizeof(w->buf)) psimp__svg_flush(w);
    }
}

static void psimp__svg_puts(psimp_svg_writer *w, const char *s) { psimp__svg_put(w, s, strlen(s)); }

/* PSIMP_OK when w may be written to: begun, and no write failed yet. */
static psimp_result psimp__svg_ready(const psimp_svg_writer *w)
{
    if (!w) return PSIMP_ERR_INVALID_ARGUMENT;
    if (w->status != PSIMP_OK) return w->status;
    return w->write ? PSIMP_OK : PSIMP_ERR_INVALID_ARGUMENT; /* a zeroed, never begun writer */
}

/* Fixed-point text of v with at most `decimals` (0..4) decimals into out (>= 32 bytes). */
static size_t psimp__svg_fmt(char *out, double v, int decimals)
{
    static const double scales[5] = {1.0, 10.0, 100.0, 1000.0, 10000.0};
    char tmp[32];
    size_t n = 0, t = 0;
    unsigned long long r, ip, fp, sc;
    int neg = v < 0.0, d;
    if (decimals < 0) decimals = 0;
    if (decimals > 4) decimals = 4;
    if (!psimp__isfinite(v)) v = 0.0;
    if (neg) v = -v;
    if (v > 1e14) v = 1e14;
    sc = (unsigned long long)scales[decimals];
    r = (unsigned long long)floor(v * scales[decimals] + 0.5);
    ip = r / sc; fp = r % sc;
    if (neg && r != 0) out[n++] = '-';
    do { tmp[t++] = (char)('0' + (int)(ip % 10)); ip /= 10; } while (ip > 0);
    while (t > 0) out[n++] = tmp[--t];
    if (fp != 0) {
        out[n++] = '.';
        for (d = decimals - 1; d >= 0; --d) { /* digits of fp, most significant first */
            unsigned long long div = (unsigned long long)scales[d];
            out[n++] = (char)('0' + (int)((fp / div) % 10));
        }
        while (out[n - 1] == '0') --n;
    }
    out[n] = '\0';
    return n;
}

static void psimp__svg_numd(psimp_svg_writer *w, double v, int decimals)
{
    char b[32];
    psimp__svg_put(w, b, psimp__svg_fmt(b, v, decimals));
}
static void psimp__svg_num(psimp_svg_writer *w, double v) { psimp__svg_numd(w, v, 2); }

static void psimp__svg_uint(psimp_svg_writer *w, size_t v)
{
    char t[32];
    size_t n = 0;
    do { t[n++] = (char)('0' + (int)(v % 10)); v /= 10; } while (v > 0);
    while (n > 0) psimp__svg_put(w, &t[--n], 1);
}

/* name="v" with a leading space, e.g. psimp__svg_attr(w, "x", 3) gives ` x="3"`. */
static void psimp__svg_attr(psimp_svg_writer *w, const char *name, double v)
{
    psimp__svg_puts(w, " ");
    psimp__svg_puts(w, name);
    psimp__svg_puts(w, "=\"");
    psimp__svg_num(w, v);
    psimp__svg_puts(w, "\"");
}

static void psimp__svg_rgb(psimp_svg_writer *w, const unsigned char *rgb)
{
    static const char hex[] = "0123456789abcdef";
    char b[7];
    int i;
    b[0] = '#';
    for (i = 0; i < 3; ++i) { b[1 + 2 * i] = hex[rgb[i] >> 4]; b[2 + 2 * i] = hex[rgb[i] & 15]; }
    psimp__svg_put(w, b, 7);
}

/* Text escaped for XML: & < > " ' as entities, other control characters as spaces. */
static void psimp__svg_escaped(psimp_svg_writer *w, const char *s)
{
    for (; *s; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '&') psimp__svg_puts(w, "&amp;");
        else if (c == '<') psimp__svg_puts(w, "&lt;");
        else if (c == '>') psimp__svg_puts(w, "&gt;");
        else if (c == '"') psimp__svg_puts(w, "&quot;");
        else if (c == '\'') psimp__svg_puts(w, "&apos;");
        else if (c < 0x20 || c == 0x7f) psimp__svg_puts(w, " ");
        else psimp__svg_put(w, s, 1);
    }
}

/* <text> start tag; anchor is NULL (start), "middle" or "end". The caller writes the content
 * and "</text>". */
static void psimp__svg_text_open(psimp_svg_writer *w, double x, double y, double size, const char *anchor)
{
    psimp__svg_puts(w, "<text");
    psimp__svg_attr(w, "x", x);
    psimp__svg_attr(w, "y", y);
    psimp__svg_attr(w, "font-size", size);
    if (anchor) { psimp__svg_puts(w, " text-anchor=\""); psimp__svg_puts(w, anchor); psimp__svg_puts(w, "\""); }
    psimp__svg_puts(w, ">");
}

static void psimp__svg_rect(psimp_svg_writer *w, double x, double y, double wd, double ht, const char *fill)
{
    psimp__svg_puts(w, "<rect");
    psimp__svg_attr(w, "x", x);
    psimp__svg_attr(w, "y", y);
    psimp__svg_attr(w, "width", wd);
    psimp__svg_attr(w, "height", ht);
    psimp__svg_puts(w, " fill=\"");
    psimp__svg_puts(w, fill);
    psimp__svg_puts(w, "\"/>\n");
}

static psimp_svg_options psimp__svg_opts(const psimp_svg_options *opt)
{
    psimp_svg_options o = opt ? *opt : psimp_svg_options_default();
    if (!(o.width_px > 0.0) || !psimp__isfinite(o.width_px)) o.width_px = 800.0;
    if (o.angle_bins <= 0) o.angle_bins = 18;
    if (o.length_bins <= 0) o.length_bins = 20;
    if (o.angle_bins > 1000) o.angle_bins = 1000;
    if (o.length_bins > 1000) o.length_bins = 1000;
    if (o.elevation_degrees == 0.0 || !psimp__isfinite(o.elevation_degrees)) o.elevation_degrees = 35.0;
    if (o.elevation_degrees > 90.0) o.elevation_degrees = 90.0;
    if (o.elevation_degrees < -90.0) o.elevation_degrees = -90.0;
    if (!psimp__isfinite(o.azimuth_degrees)) o.azimuth_degrees = -60.0;
    if (!(o.stroke_px > 0.0) || !psimp__isfinite(o.stroke_px)) o.stroke_px = 0.6;
    return o;
}

PSIMP_API psimp_svg_options psimp_svg_options_default(void)
{
    psimp_svg_options o;
    memset(&o, 0, sizeof(o));
    o.width_px = 800.0;
    o.draw_histograms = 1;
    o.draw_counts = 1;
    o.angle_bins = 18;
    o.length_bins = 20;
    o.azimuth_degrees = -60.0;
    o.elevation_degrees = 35.0;
    o.stroke_px = 0.6;
    return o;
}

/* ---- the partition: validation and histograms ---- */

/* Every index in range and every coordinate finite, so that drawing cannot fail half-way. */
static psimp_result psimp__svg_check_partition(const psimp_partition *p)
{
    size_t i, H = p->halfedge_count, V = p->vertex_count, L = p->line_count;
    if ((H && !p->halfedges) || (V && !p->vertices) || (L && !p->lines) || (p->face_count && !p->faces) ||
        (p->segment_count && !p->segments))
        return PSIMP_ERR_INVALID_ARGUMENT;
    if (!psimp__isfinite(p->frame.cx) || !psimp__isfinite(p->frame.cy) || !psimp__isfinite(p->frame.scale))
        return PSIMP_ERR_NONFINITE;
    if (!(p->frame.scale > 0.0)) return PSIMP_ERR_INVALID_ARGUMENT;
    for (i = 0; i < 4; ++i)
        if (!psimp__isfinite(p->box[i])) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < p->face_count; ++i)
        if (p->faces[i].first > H || p->faces[i].count > H - p->faces[i].first) return PSIMP_ERR_INVALID_ARGUMENT;
    for (i = 0; i < H; ++i) {
        const psimp_partition_halfedge *h = &p->halfedges[i];
        if (h->origin >= V || h->line >= L || (h->twin != PSIMP_NONE && h->twin >= H))
            return PSIMP_ERR_INVALID_ARGUMENT;
    }
    for (i = 0; i < V; ++i)
        if (!psimp__isfinite(p->vertices[i].x) || !psimp__isfinite(p->vertices[i].y)) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < L; ++i) {
        psimp_line2 l = p->lines[i].line;
        if (!psimp__isfinite(l.a) || !psimp__isfinite(l.b)) return PSIMP_ERR_NONFINITE;
        if (l.a == 0.0 && l.b == 0.0) return PSIMP_ERR_INVALID_ARGUMENT;
    }
    for (i = 0; i < p->segment_count; ++i) {
        const psimp_segment2 *s = &p->segments[i];
        if (!psimp__isfinite(s->x0) || !psimp__isfinite(s->y0) || !psimp__isfinite(s->x1) || !psimp__isfinite(s->y1))
            return PSIMP_ERR_NONFINITE;
    }
    return PSIMP_OK;
}

static size_t psimp__svg_bin(double v, double range, size_t n)
{
    double t = v / range * (double)n;
    if (!(t > 0.0)) return 0;
    return t >= (double)n ? n - 1 : (size_t)t;
}

/* Visits the (vertex, line) incidences: both ends of every face half-edge, and each vertex's
 * two defining lines. Pass 0 counts into offs[v]; pass 1 appends at ent[offs[v]++]. */
static void psimp__svg_incidences(const psimp_partition *p, size_t *offs, psimp_index *ent, int pass)
{
    size_t f, v;
    for (f = 0; f < p->face_count; ++f) {
        psimp_index first = p->faces[f].first, n = p->faces[f].count, i;
        for (i = 0; i < n; ++i) {
            psimp_index line = p->halfedges[first + i].line;
            size_t a = p->halfedges[first + i].origin, b = p->halfedges[first + (i + 1) % n].origin;
            if (pass == 0) { offs[a]++; offs[b]++; }
            else { ent[offs[a]++] = line; ent[offs[b]++] = line; }
        }
    }
    for (v = 0; v < p->vertex_count; ++v) {
        psimp_index l0 = p->vertices[v].line0, l1 = p->vertices[v].line1;
        if (l0 < p->line_count) { if (pass == 0) offs[v]++; else ent[offs[v]++] = l0; }
        if (l1 < p->line_count) { if (pass == 0) offs[v]++; else ent[offs[v]++] = l1; }
    }
}

/* The lines at each vertex, CSR: lines of vertex v are ent[offs[v] .. offs[v + 1]) (with
 * repeats); offs has vertex_count + 1 entries, ent *out_total (>= 1). */
static psimp_result psimp__svg_vertex_lines(const psimp_partition *p, void *ctx, size_t **out_offs,
                                            psimp_index **out_ent, size_t *out_total)
{
    size_t V = p->vertex_count, total = 0, v, c, *offs;
    psimp_index *ent;
    *out_offs = NULL; *out_ent = NULL; *out_total = 0;
    if (V == SIZE_MAX) return PSIMP_ERR_TOO_LARGE;
    offs = PSIMP__CAST(size_t *, psimp__calloc_array(ctx, V + 1, sizeof(size_t)));
    if (!offs) return PSIMP_ERR_OUT_OF_MEMORY;
    psimp__svg_incidences(p, offs, NULL, 0);
    /* counts -> starts; the total is at most 2 (sum of face sizes + V), far from SIZE_MAX */
    for (v = 0; v < V; ++v) { c = offs[v]; offs[v] = total; total += c; }
    offs[V] = total;
    ent = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, total ? total : 1, sizeof(psimp_index)));
    if (!ent) { psimp__free(ctx, offs, (V + 1) * sizeof(size_t)); return PSIMP_ERR_OUT_OF_MEMORY; }
    psimp__svg_incidences(p, offs, ent, 1);
    for (v = V; v > 0; --v) offs[v] = offs[v - 1]; /* the fill advanced each start to the next */
    offs[0] = 0;
    *out_offs = offs; *out_ent = ent; *out_total = total ? total : 1;
    return PSIMP_OK;
}

/* Deviation |90 - angle| in degrees between two lines (any scale). */
static double psimp__svg_deviation(psimp_line2 a, psimp_line2 b)
{
    double dot = fabs(a.a * b.a + a.b * b.b), cross = fabs(a.a * b.b - a.b * b.a);
    return atan2(dot, cross) * (180.0 / PSIMP__SVG_PI);
}

/* Pairs of distinct non-box lines at each vertex. Orthogonality uses the test of
 * psimp_partition_count_orthogonal (|dot2d| <= sin tol), so the two counts agree. */
static void psimp__svg_count_angles(const psimp_partition *p, const size_t *offs, const psimp_index *ent,
                                    size_t *bins, size_t n, double range, psimp_partition_stats *st)
{
    double s = sin(PSIMP_ORTHOGONAL_DEGREES * PSIMP__SVG_PI / 180.0);
    size_t v, i, j, k;
    for (v = 0; v < p->vertex_count; ++v) {
        for (i = offs[v]; i < offs[v + 1]; ++i) {
            if (p->lines[ent[i]].is_boundary) continue;
            for (k = offs[v]; k < i && ent[k] != ent[i]; ++k) {}
            if (k < i) continue; /* a repeat of an earlier line */
            for (j = i + 1; j < offs[v + 1]; ++j) {
                psimp_line2 a = p->lines[ent[i]].line, b = p->lines[ent[j]].line;
                if (ent[j] == ent[i] || p->lines[ent[j]].is_boundary) continue;
                for (k = offs[v]; k < j && ent[k] != ent[j]; ++k) {}
                if (k < j) continue;
                st->pair_count++;
                if (fabs(psimp_line2_dot2d(a, b)) <= s) st->orthogonal_count++;
                if (n) bins[psimp__svg_bin(psimp__svg_deviation(a, b), range, n)]++;
            }
        }
    }
}

static double psimp__svg_halfedge_length(const psimp_partition *p, psimp_index first, psimp_index n, psimp_index i)
{
    const psimp_partition_vertex *a = &p->vertices[p->halfedges[first + i].origin];
    const psimp_partition_vertex *b = &p->vertices[p->halfedges[first + (i + 1) % n].origin];
    double dx = b->x - a->x, dy = b->y - a->y;
    return sqrt(dx * dx + dy * dy) * p->frame.scale;
}

/* Edge lengths: pass 0 gets min/max/count, then the bins (twin pairs once). */
static void psimp__svg_count_lengths(const psimp_partition *p, size_t *bins, size_t n, double range,
                                     psimp_partition_stats *st)
{
    size_t f, pass;
    for (pass = 0; pass < 2; ++pass) {
        if (pass == 1) {
            st->length_range = range > 0.0 ? range : (st->length_max > 0.0 ? st->length_max : 1.0);
            if (!n) break;
        }
        for (f = 0; f < p->face_count; ++f) {
            psimp_index first = p->faces[f].first, cnt = p->faces[f].count, i;
            for (i = 0; i < cnt; ++i) {
                psimp_index h = first + i, t = p->halfedges[h].twin;
                double len;
                if (t != PSIMP_NONE && t < h) continue;
                len = psimp__svg_halfedge_length(p, first, cnt, i);
                if (pass == 1) { bins[psimp__svg_bin(len, st->length_range, n)]++; continue; }
                if (st->edge_count == 0 || len < st->length_min) st->length_min = len;
                if (len > st->length_max) st->length_max = len;
                st->edge_count++;
            }
        }
    }
}

PSIMP_API psimp_result psimp_partition_histograms(const psimp_partition *p,
                                                  size_t *angle_bins, size_t n_angle, double angle_range_degrees,
                                                  size_t *length_bins, size_t n_length, double length_range,
                                                  void *alloc_ctx, psimp_partition_stats *out)
{
    psimp_partition_stats st;
    psimp_result r;
    size_t *offs = NULL, total = 0;
    psimp_index *ent = NULL;
    memset(&st, 0, sizeof(st));
    if (angle_bins) memset(angle_bins, 0, n_angle * sizeof(size_t));
    if (length_bins) memset(length_bins, 0, n_length * sizeof(size_t));
    if (out) memset(out, 0, sizeof(*out));
    if (!p || (n_angle && !angle_bins) || (n_length && !length_bins) || !(angle_range_degrees >= 0.0) ||
        !(length_range >= 0.0) || !psimp__isfinite(angle_range_degrees) || !psimp__isfinite(length_range))
        return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_check_partition(p);
    if (r != PSIMP_OK) return r;
    r = psimp__svg_vertex_lines(p, alloc_ctx, &offs, &ent, &total);
    if (r != PSIMP_OK) return r;
    st.line_count = p->line_count;
    st.vertex_count = p->vertex_count;
    st.face_count = p->face_count;
    st.angle_range_degrees = angle_range_degrees > 0.0 ? angle_range_degrees : 90.0;
    psimp__svg_count_angles(p, offs, ent, angle_bins, n_angle, st.angle_range_degrees, &st);
    psimp__svg_count_lengths(p, length_bins, n_length, length_range, &st);
    psimp__free(alloc_ctx, offs, (p->vertex_count + 1) * sizeof(size_t));
    psimp__free(alloc_ctx, ent, total * sizeof(psimp_index));
    if (out) *out = st;
    return PSIMP_OK;
}

/* ---- the partition picture ---- */

/* Vertical layout of a picture `width` pixels wide (the drawing's height excluded). */
typedef struct psimp__svg_layout {
    double fs, pad, title_h, counts_h, hist_h;
} psimp__svg_layout;

static psimp__svg_layout psimp__svg_layout_for(double width, const psimp_svg_options *o, int hist_allowed)
{
    psimp__svg_layout L;
    L.fs = width / 55.0;
    if (L.fs < 7.0) L.fs = 7.0;
    if (L.fs > 13.0) L.fs = 13.0;
    L.pad = 0.8 * L.fs;
    L.title_h = o->title ? 2.0 * L.fs : 0.0;
    L.counts_h = o->draw_counts ? 1.8 * L.fs : 0.0;
    L.hist_h = 0.0;
    if (hist_allowed && o->draw_histograms) {
        L.hist_h = 0.24 * width;
        if (L.hist_h < 9.0 * L.fs) L.hist_h = 9.0 * L.fs;
    }
    return L;
}

/* World extent drawn: the box, or the vertices' bounding box when the box is empty. */
static void psimp__svg_extent(const psimp_partition *p, double e[4])
{
    size_t i;
    memcpy(e, p->box, 4 * sizeof(double));
    if (e[2] > e[0] && e[3] > e[1]) return;
    for (i = 0; i < p->vertex_count; ++i) {
        psimp_vec2 q, n;
        n.x = p->vertices[i].x; n.y = p->vertices[i].y;
        q = psimp_frame_to_world(&p->frame, n);
        if (i == 0 || q.x < e[0]) e[0] = q.x;
        if (i == 0 || q.y < e[1]) e[1] = q.y;
        if (i == 0 || q.x > e[2]) e[2] = q.x;
        if (i == 0 || q.y > e[3]) e[3] = q.y;
    }
    if (!(e[2] > e[0])) { e[0] -= 0.5; e[2] = e[0] + 1.0; }
    if (!(e[3] > e[1])) { e[1] -= 0.5; e[3] = e[1] + 1.0; }
}

/* world -> pixels: px = ox + (x - e0) k, py = oy + (e3 - y) k (y up in the world). */
typedef struct psimp__svg_map { double e0, e3, k, ox, oy; } psimp__svg_map;

static void psimp__svg_point(psimp_svg_writer *w, const psimp__svg_map *m, double x, double y)
{
    psimp__svg_num(w, m->ox + (x - m->e0) * m->k);
    psimp__svg_puts(w, ",");
    psimp__svg_num(w, m->oy + (m->e3 - y) * m->k);
}

static const unsigned char psimp__svg_palette[8][3] = {
    {0xc6, 0xdb, 0xef}, {0xfd, 0xd9, 0xb4}, {0xcd, 0xeb, 0xc5}, {0xf9, 0xcc, 0xcc},
    {0xdc, 0xd6, 0xec}, {0xf3, 0xe8, 0xc0}, {0xcc, 0xec, 0xee}, {0xf1, 0xd3, 0xe6}};

/* Greedy colouring: each face takes the first palette entry unused by its already coloured
 * neighbours, searching from a face-dependent start so that the colours spread. */
static unsigned char *psimp__svg_face_colours(const psimp_partition *p, void *ctx)
{
    size_t f;
    unsigned char *c = PSIMP__CAST(unsigned char *, psimp__alloc(ctx, p->face_count ? p->face_count : 1));
    if (!c) return NULL;
    for (f = 0; f < p->face_count; ++f) {
        unsigned used = 0, i, start = (unsigned)((f * 3) % 8);
        psimp_index k;
        for (k = 0; k < p->faces[f].count; ++k) {
            psimp_index t = p->halfedges[p->faces[f].first + k].twin, g;
            if (t == PSIMP_NONE) continue;
            g = p->halfedges[t].face;
            if (g < f) used |= 1u << c[g];
        }
        c[f] = (unsigned char)start;
        for (i = 0; i < 8; ++i)
            if (!(used & (1u << ((start + i) % 8)))) { c[f] = (unsigned char)((start + i) % 8); break; }
    }
    return c;
}

static void psimp__svg_value_colour(double v, unsigned char rgb[3])
{
    if (!psimp__isfinite(v)) { rgb[0] = rgb[1] = rgb[2] = 0xcc; return; }
    if (v < 0.0) v = 0.0;
    if (v > 1.0) v = 1.0;
    rgb[0] = (unsigned char)floor(255.0 - 40.0 * v + 0.5);
    rgb[1] = (unsigned char)floor(255.0 - 207.0 * v + 0.5);
    rgb[2] = (unsigned char)floor(255.0 - 216.0 * v + 0.5);
}

static void psimp__svg_faces(psimp_svg_writer *w, const psimp_partition *p, const psimp__svg_map *m,
                             const unsigned char *colours, const psimp_svg_options *o)
{
    size_t f;
    psimp__svg_puts(w, "<g stroke=\"#333\" stroke-linejoin=\"round\"");
    psimp__svg_attr(w, "stroke-width", o->stroke_px);
    psimp__svg_puts(w, ">\n");
    for (f = 0; f < p->face_count; ++f) {
        psimp_index k;
        unsigned char rgb[3];
        if (o->face_values) psimp__svg_value_colour(o->face_values[f], rgb);
        else memcpy(rgb, psimp__svg_palette[colours[f]], 3);
        psimp__svg_puts(w, "<polygon fill=\"");
        psimp__svg_rgb(w, rgb);
        psimp__svg_puts(w, "\" points=\"");
        for (k = 0; k < p->faces[f].count; ++k) {
            const psimp_partition_vertex *v = &p->vertices[p->halfedges[p->faces[f].first + k].origin];
            psimp_vec2 n, q;
            n.x = v->x; n.y = v->y;
            q = psimp_frame_to_world(&p->frame, n);
            if (k) psimp__svg_puts(w, " ");
            psimp__svg_point(w, m, q.x, q.y);
        }
        psimp__svg_puts(w, "\"/>\n");
    }
    psimp__svg_puts(w, "</g>\n");
}

static void psimp__svg_segments(psimp_svg_writer *w, const psimp_partition *p, const psimp__svg_map *m,
                                const psimp_svg_options *o)
{
    size_t i;
    if (!p->segment_count) return;
    psimp__svg_puts(w, "<path fill=\"none\" stroke=\"#d62728\" stroke-linecap=\"round\"");
    psimp__svg_attr(w, "stroke-width", 2.5 * o->stroke_px);
    psimp__svg_puts(w, " d=\"");
    for (i = 0; i < p->segment_count; ++i) {
        const psimp_segment2 *s = &p->segments[i];
        psimp__svg_puts(w, i ? " M" : "M");
        psimp__svg_point(w, m, s->x0, s->y0);
        psimp__svg_puts(w, " L");
        psimp__svg_point(w, m, s->x1, s->y1);
    }
    psimp__svg_puts(w, "\"/>\n");
}

/* One histogram panel: bars of `bins` scaled to the largest, and `highlight` drawn darker at the
 * foot of bin 0 (the exactly orthogonal pairs). */
typedef struct psimp__svg_hist {
    double x, y, w, h, fs, range;
    const size_t *bins;
    size_t n, highlight;
    const char *title, *unit, *fill;
} psimp__svg_hist;

static void psimp__svg_hist_labels(psimp_svg_writer *w, const psimp__svg_hist *g, double px0, double px1,
                                   double py0, double py1, size_t top)
{
    int dec = g->range >= 100.0 ? 0 : g->range >= 10.0 ? 1 : 2, i;
    static const char *anchors[3] = {"start", "middle", "end"};
    psimp__svg_text_open(w, px0 - 0.3 * g->fs, py1, 0.85 * g->fs, "end");
    psimp__svg_puts(w, "0</text>\n");
    psimp__svg_text_open(w, px0 - 0.3 * g->fs, py0 + 0.8 * g->fs, 0.85 * g->fs, "end");
    psimp__svg_uint(w, top);
    psimp__svg_puts(w, "</text>\n");
    for (i = 0; i < 3; ++i) {
        psimp__svg_text_open(w, px0 + (px1 - px0) * 0.5 * i, py1 + 1.1 * g->fs, 0.85 * g->fs, anchors[i]);
        psimp__svg_numd(w, g->range * 0.5 * i, dec);
        if (i == 2) psimp__svg_puts(w, g->unit);
        psimp__svg_puts(w, "</text>\n");
    }
}

static void psimp__svg_hist_draw(psimp_svg_writer *w, const psimp__svg_hist *g)
{
    double px0 = g->x + 3.0 * g->fs, px1 = g->x + g->w - 0.6 * g->fs;
    double py0 = g->y + 1.9 * g->fs, py1 = g->y + g->h - 1.8 * g->fs, bw, hh = py1 - py0;
    size_t i, top = 0;
    for (i = 0; i < g->n; ++i) if (g->bins[i] > top) top = g->bins[i];
    bw = (px1 - px0) / (double)(g->n ? g->n : 1);
    psimp__svg_puts(w, "<g>\n");
    psimp__svg_text_open(w, g->x + 0.5 * g->w, g->y + 1.1 * g->fs, g->fs, "middle");
    psimp__svg_puts(w, g->title);
    psimp__svg_puts(w, "</text>\n");
    psimp__svg_rect(w, px0, py0, px1 - px0, hh, "#f7f7f7");
    for (i = 0; i < g->n && top > 0; ++i) {
        double bh = hh * (double)g->bins[i] / (double)top;
        if (g->bins[i] == 0) continue;
        psimp__svg_rect(w, px0 + bw * (double)i + 0.1 * bw, py1 - bh, 0.8 * bw, bh, g->fill);
        if (i == 0 && g->highlight > 0) {
            double eh = hh * (double)g->highlight / (double)top;
            psimp__svg_rect(w, px0 + 0.1 * bw, py1 - eh, 0.8 * bw, eh, "#1b3a6b");
        }
    }
    psimp__svg_puts(w, "<path fill=\"none\" stroke=\"#444\" stroke-width=\"0.8\" d=\"M");
    psimp__svg_num(w, px0); psimp__svg_puts(w, " "); psimp__svg_num(w, py0);
    psimp__svg_puts(w, " V"); psimp__svg_num(w, py1);
    psimp__svg_puts(w, " H"); psimp__svg_num(w, px1);
    psimp__svg_puts(w, "\"/>\n");
    psimp__svg_hist_labels(w, g, px0, px1, py0, py1, top);
    psimp__svg_puts(w, "</g>\n");
}

static void psimp__svg_counts(psimp_svg_writer *w, const psimp_partition *p, const psimp_partition_stats *st,
                              double x, double y, double fs)
{
    psimp__svg_text_open(w, x, y, fs, NULL);
    psimp__svg_puts(w, "lines "); psimp__svg_uint(w, st->line_count);
    psimp__svg_puts(w, " \xc2\xb7 vertices "); psimp__svg_uint(w, st->vertex_count);
    psimp__svg_puts(w, " \xc2\xb7 edges "); psimp__svg_uint(w, st->edge_count);
    psimp__svg_puts(w, " \xc2\xb7 faces "); psimp__svg_uint(w, st->face_count);
    psimp__svg_puts(w, " \xc2\xb7 orthogonal pairs "); psimp__svg_uint(w, st->orthogonal_count);
    psimp__svg_puts(w, " of "); psimp__svg_uint(w, st->pair_count);
    if (p->segment_count) { psimp__svg_puts(w, " \xc2\xb7 segments "); psimp__svg_uint(w, p->segment_count); }
    psimp__svg_puts(w, "</text>\n");
}

/* Everything the partition picture needs, computed before anything is written. */
typedef struct psimp__svg_pdata {
    psimp__svg_layout L;
    psimp_partition_stats st;
    unsigned char *colours;
    size_t *bins;             /* angle bins, then length bins */
    size_t nbins;
} psimp__svg_pdata;

static void psimp__svg_pdata_free(psimp__svg_pdata *d, const psimp_partition *p, void *ctx)
{
    psimp__free(ctx, d->colours, p->face_count ? p->face_count : 1);
    psimp__free(ctx, d->bins, d->nbins * sizeof(size_t));
    d->colours = NULL; d->bins = NULL;
}

static psimp_result psimp__svg_pdata_make(psimp__svg_pdata *d, const psimp_partition *p, const psimp_svg_options *o)
{
    psimp_result r;
    size_t na = (size_t)o->angle_bins;
    memset(d, 0, sizeof(*d));
    r = psimp__svg_check_partition(p);
    if (r != PSIMP_OK) return r;
    d->nbins = na + (size_t)o->length_bins;
    d->bins = PSIMP__CAST(size_t *, psimp__calloc_array(o->alloc_ctx, d->nbins, sizeof(size_t)));
    if (!o->face_values) d->colours = psimp__svg_face_colours(p, o->alloc_ctx);
    if (!d->bins || (!o->face_values && !d->colours)) r = PSIMP_ERR_OUT_OF_MEMORY;
    if (r == PSIMP_OK)
        r = psimp_partition_histograms(p, d->bins, na, 90.0, d->bins + na, (size_t)o->length_bins, 0.0,
                                       o->alloc_ctx, &d->st);
    if (r == PSIMP_OK && o->progress && o->progress(o->progress_user, "svg", 0.0)) r = PSIMP_ERR_CANCELLED;
    if (r != PSIMP_OK) psimp__svg_pdata_free(d, p, o->alloc_ctx);
    return r;
}

static void psimp__svg_title(psimp_svg_writer *w, const psimp_svg_options *o, const psimp__svg_layout *L,
                             double x, double y)
{
    if (!o->title) return;
    psimp__svg_puts(w, "<text font-weight=\"bold\"");
    psimp__svg_attr(w, "x", x + L->pad);
    psimp__svg_attr(w, "y", y + 1.45 * L->fs);
    psimp__svg_attr(w, "font-size", 1.2 * L->fs);
    psimp__svg_puts(w, ">");
    psimp__svg_escaped(w, o->title);
    psimp__svg_puts(w, "</text>\n");
}

static void psimp__svg_partition_hists(psimp_svg_writer *w, const psimp__svg_pdata *d, const psimp_svg_options *o,
                                       double x, double y, double width)
{
    psimp__svg_hist g;
    const psimp__svg_layout *L = &d->L;
    g.w = 0.5 * (width - 3.0 * L->pad);
    g.h = L->hist_h - L->pad;
    g.y = y;
    g.fs = L->fs;
    g.x = x + L->pad;
    g.bins = d->bins; g.n = (size_t)o->angle_bins; g.range = d->st.angle_range_degrees;
    g.highlight = d->st.orthogonal_count;
    g.title = "angle deviation from 90\xc2\xb0 (dark: &lt; 1e-4\xc2\xb0)"; g.unit = "\xc2\xb0"; g.fill = "#7ea6d8";
    psimp__svg_hist_draw(w, &g);
    g.x = x + 2.0 * L->pad + g.w;
    g.bins = d->bins + o->angle_bins; g.n = (size_t)o->length_bins; g.range = d->st.length_range;
    g.highlight = 0;
    g.title = "edge length"; g.unit = " m"; g.fill = "#8cc084";
    psimp__svg_hist_draw(w, &g);
}

PSIMP_API psimp_result psimp_svg_partition_at(psimp_svg_writer *w, const psimp_partition *p,
                                              double x, double y, double width, double height,
                                              const psimp_svg_options *opt)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp__svg_pdata d;
    psimp__svg_map m;
    psimp_result r;
    double e[4], aw, ah, k;
    if ((r = psimp__svg_ready(w)) != PSIMP_OK) return r;
    if (!p || !psimp__isfinite(x) || !psimp__isfinite(y) || !(width > 0.0) || !(height > 0.0) ||
        !psimp__isfinite(width) || !psimp__isfinite(height))
        return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_pdata_make(&d, p, &o);
    if (r != PSIMP_OK) return r;
    d.L = psimp__svg_layout_for(width, &o, 1);
    psimp__svg_extent(p, e);
    aw = width - 2.0 * d.L.pad;
    ah = height - d.L.title_h - d.L.counts_h - d.L.hist_h - 2.0 * d.L.pad;
    if (aw < 1.0) aw = 1.0;
    if (ah < 1.0) ah = 1.0;
    k = aw / (e[2] - e[0]);
    if (ah / (e[3] - e[1]) < k) k = ah / (e[3] - e[1]);
    m.e0 = e[0]; m.e3 = e[3]; m.k = k;
    m.ox = x + d.L.pad + 0.5 * (aw - (e[2] - e[0]) * k);
    m.oy = y + d.L.title_h + d.L.pad + 0.5 * (ah - (e[3] - e[1]) * k);
    psimp__svg_puts(w, "<g>\n");
    psimp__svg_title(w, &o, &d.L, x, y);
    psimp__svg_faces(w, p, &m, d.colours, &o);
    if (o.draw_segments) psimp__svg_segments(w, p, &m, &o);
    if (o.draw_counts)
        psimp__svg_counts(w, p, &d.st, x + d.L.pad, y + height - d.L.hist_h - 0.55 * d.L.counts_h, 0.95 * d.L.fs);
    if (o.draw_histograms) psimp__svg_partition_hists(w, &d, &o, x, y + height - d.L.hist_h, width);
    psimp__svg_puts(w, "</g>\n");
    psimp__svg_pdata_free(&d, p, o.alloc_ctx);
    return w->status;
}

PSIMP_API double psimp_svg_partition_height(const psimp_partition *p, const psimp_svg_options *opt, double width_px)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp__svg_layout L;
    double e[4], W = width_px > 0.0 && psimp__isfinite(width_px) ? width_px : o.width_px;
    if (!p || psimp__svg_check_partition(p) != PSIMP_OK) return 0.0;
    L = psimp__svg_layout_for(W, &o, 1);
    psimp__svg_extent(p, e);
    return floor(L.title_h + 2.0 * L.pad + (W - 2.0 * L.pad) * (e[3] - e[1]) / (e[2] - e[0]) + L.counts_h +
                 L.hist_h + 0.999);
}

/* ---- documents ---- */

PSIMP_API psimp_result psimp_svg_begin(psimp_svg_writer *w, psimp_write_fn write, void *user,
                                       double width_px, double height_px)
{
    if (!w) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(w, 0, sizeof(*w));
    w->status = PSIMP_ERR_INVALID_ARGUMENT;
    if (!write || !(width_px > 0.0) || !(height_px > 0.0) || !psimp__isfinite(width_px) ||
        !psimp__isfinite(height_px))
        return PSIMP_ERR_INVALID_ARGUMENT;
    w->write = write;
    w->user = user;
    w->status = PSIMP_OK;
    psimp__svg_puts(w, "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\"");
    psimp__svg_attr(w, "width", width_px);
    psimp__svg_attr(w, "height", height_px);
    psimp__svg_puts(w, " viewBox=\"0 0 ");
    psimp__svg_num(w, width_px);
    psimp__svg_puts(w, " ");
    psimp__svg_num(w, height_px);
    psimp__svg_puts(w, "\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" fill=\"#222\">\n");
    psimp__svg_puts(w, "<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>\n");
    return w->status;
}

PSIMP_API psimp_result psimp_svg_text(psimp_svg_writer *w, double x, double y, double size_px, const char *text)
{
    psimp_result r = psimp__svg_ready(w);
    if (r != PSIMP_OK) return r;
    if (!text || !psimp__isfinite(x) || !psimp__isfinite(y) || !psimp__isfinite(size_px) || size_px < 0.0)
        return PSIMP_ERR_INVALID_ARGUMENT;
    psimp__svg_text_open(w, x, y, size_px > 0.0 ? size_px : 12.0, NULL);
    psimp__svg_escaped(w, text);
    psimp__svg_puts(w, "</text>\n");
    return w->status;
}

PSIMP_API psimp_result psimp_svg_end(psimp_svg_writer *w)
{
    psimp_result r = psimp__svg_ready(w);
    if (r != PSIMP_OK) return r;
    psimp__svg_puts(w, "</svg>\n");
    psimp__svg_flush(w);
    return w->status;
}

PSIMP_API psimp_result psimp_svg_partition(const psimp_partition *p, const psimp_svg_options *opt,
                                           psimp_write_fn write, void *user)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp_svg_writer w;
    psimp_result r;
    double h;
    if (!p || !write) return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_check_partition(p);
    if (r != PSIMP_OK) return r;
    h = psimp_svg_partition_height(p, &o, o.width_px);
    r = psimp_svg_begin(&w, write, user, o.width_px, h);
    if (r == PSIMP_OK) r = psimp_svg_partition_at(&w, p, 0.0, 0.0, o.width_px, h, &o);
    if (r == PSIMP_OK) r = psimp_svg_end(&w);
    return r;
}

/* ---- the mesh picture ---- */

/* Orthographic view: screen right r, screen up u, towards the viewer v (depth grows nearer). */
typedef struct psimp__svg_view {
    double r[3], u[3], v[3], c[3];  /* c: centre of the referenced vertices' bounding box */
    double s0[2], s1[2];            /* projected bounding box (r, u) */
} psimp__svg_view;

static psimp_result psimp__svg_check_mesh(const psimp_mesh *m)
{
    size_t f, k;
    if ((m->vertex_count && !m->positions) || (m->face_count && (!m->face_offsets || !m->face_indices)) ||
        (m->group_count && !m->groups))
        return PSIMP_ERR_INVALID_ARGUMENT;
    for (f = 0; f < m->face_count; ++f) {
        if (m->face_offsets[f] > m->face_offsets[f + 1]) return PSIMP_ERR_INVALID_ARGUMENT;
        if (m->face_group && m->face_group[f] != PSIMP_NONE && m->face_group[f] >= m->group_count)
            return PSIMP_ERR_INVALID_ARGUMENT;
        for (k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k) {
            const double *q;
            if (m->face_indices[k] >= m->vertex_count) return PSIMP_ERR_INVALID_ARGUMENT;
            q = m->positions + 3 * (size_t)m->face_indices[k];
            if (!psimp__isfinite(q[0]) || !psimp__isfinite(q[1]) || !psimp__isfinite(q[2])) return PSIMP_ERR_NONFINITE;
        }
    }
    return PSIMP_OK;
}

static void psimp__svg_project(const psimp__svg_view *vw, const double *q, double out[3])
{
    double d[3];
    d[0] = q[0] - vw->c[0]; d[1] = q[1] - vw->c[1]; d[2] = q[2] - vw->c[2];
    out[0] = d[0] * vw->r[0] + d[1] * vw->r[1] + d[2] * vw->r[2];
    out[1] = d[0] * vw->u[0] + d[1] * vw->u[1] + d[2] * vw->u[2];
    out[2] = d[0] * vw->v[0] + d[1] * vw->v[1] + d[2] * vw->v[2];
}

/* The view of opt's azimuth and elevation, and the projected bounds of the mesh (checked). */
static void psimp__svg_view_make(const psimp_mesh *m, const psimp_svg_options *o, psimp__svg_view *vw)
{
    double az = o->azimuth_degrees * (PSIMP__SVG_PI / 180.0), el = o->elevation_degrees * (PSIMP__SVG_PI / 180.0);
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0}, s[3];
    size_t k, n = m->face_count ? m->face_offsets[m->face_count] : 0, i, first = 1;
    vw->v[0] = cos(el) * cos(az); vw->v[1] = cos(el) * sin(az); vw->v[2] = sin(el);
    vw->r[0] = -sin(az); vw->r[1] = cos(az); vw->r[2] = 0.0;
    vw->u[0] = -sin(el) * cos(az); vw->u[1] = -sin(el) * sin(az); vw->u[2] = cos(el);
    for (k = m->face_offsets ? m->face_offsets[0] : 0; k < n; ++k, first = 0) {
        const double *q = m->positions + 3 * (size_t)m->face_indices[k];
        for (i = 0; i < 3; ++i) {
            if (first || q[i] < lo[i]) lo[i] = q[i];
            if (first || q[i] > hi[i]) hi[i] = q[i];
        }
    }
    for (i = 0; i < 3; ++i) vw->c[i] = 0.5 * (lo[i] + hi[i]);
    vw->s0[0] = vw->s0[1] = vw->s1[0] = vw->s1[1] = 0.0;
    for (k = m->face_offsets ? m->face_offsets[0] : 0, first = 1; k < n; ++k, first = 0) {
        psimp__svg_project(vw, m->positions + 3 * (size_t)m->face_indices[k], s);
        for (i = 0; i < 2; ++i) {
            if (first || s[i] < vw->s0[i]) vw->s0[i] = s[i];
            if (first || s[i] > vw->s1[i]) vw->s1[i] = s[i];
        }
    }
    for (i = 0; i < 2; ++i)
        if (!(vw->s1[i] > vw->s0[i])) { vw->s0[i] -= 0.5; vw->s1[i] = vw->s0[i] + 1.0; }
}

static int psimp__svg_face_kind(const psimp_mesh *m, size_t f)
{
    if (!m->face_group || m->face_group[f] == PSIMP_NONE) return PSIMP_SURFACE_NONE;
    return m->groups[m->face_group[f]].kind;
}

typedef struct psimp__svg_mface {
    double depth;
    psimp_index face;
    int layer;                  /* 0: ground, drawn first when seen from above; 1: the rest */
    unsigned char rgb[3];
} psimp__svg_mface;

static int psimp__svg_mface_cmp(const void *a, const void *b, void *ctx)
{
    const psimp__svg_mface *x = PSIMP__CAST(const psimp__svg_mface *, a);
    const psimp__svg_mface *y = PSIMP__CAST(const psimp__svg_mface *, b);
    (void)ctx;
    if (x->layer != y->layer) return x->layer < y->layer ? -1 : 1;
    if (x->depth != y->depth) return x->depth < y->depth ? -1 : 1;
    return 0;
}

/* Fills rec for face f; returns 0 when the face is degenerate or culled. Newell normal, Lambert
 * shading with a fixed light from the south-west, high up. */
static int psimp__svg_mface_make(const psimp_mesh *m, const psimp__svg_view *vw, const psimp_svg_options *o,
                                 size_t f, psimp__svg_mface *rec)
{
    static const unsigned char base[4][3] = {{200, 190, 170}, {184, 92, 70}, {226, 224, 218}, {160, 178, 150}};
    static const double light[3] = {-0.3714, -0.5571, 0.7428}; /* (-2, -3, 4) normalized */
    double nrm[3] = {0, 0, 0}, depth = 0.0, len, ndv, lam, s[3];
    size_t a = m->face_offsets[f], b = m->face_offsets[f + 1], k, i;
    int kind = psimp__svg_face_kind(m, f);
    if (b - a < 3) return 0;
    for (k = a; k < b; ++k) {
        const double *p0 = m->positions + 3 * (size_t)m->face_indices[k];
        const double *p1 = m->positions + 3 * (size_t)m->face_indices[k + 1 < b ? k + 1 : a];
        double d0[3], d1[3];
        for (i = 0; i < 3; ++i) { d0[i] = p0[i] - vw->c[i]; d1[i] = p1[i] - vw->c[i]; }
        nrm[0] += (d0[1] - d1[1]) * (d0[2] + d1[2]);
        nrm[1] += (d0[2] - d1[2]) * (d0[0] + d1[0]);
        nrm[2] += (d0[0] - d1[0]) * (d0[1] + d1[1]);
        psimp__svg_project(vw, p0, s);
        depth += s[2];
    }
    len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    if (!(len > 0.0) || !psimp__isfinite(len)) return 0;
    for (i = 0; i < 3; ++i) nrm[i] /= len;
    ndv = nrm[0] * vw->v[0] + nrm[1] * vw->v[1] + nrm[2] * vw->v[2];
    if (ndv <= 1e-9 && !o->draw_backfaces) return 0; /* edge-on counts as turned away */
    if (ndv < 0.0) for (i = 0; i < 3; ++i) nrm[i] = -nrm[i];
    lam = nrm[0] * light[0] + nrm[1] * light[1] + nrm[2] * light[2];
    lam = 0.55 + 0.45 * (lam > 0.0 ? lam : 0.0);
    if (kind < 0 || kind > 3) kind = 0;
    for (i = 0; i < 3; ++i) rec->rgb[i] = (unsigned char)floor(base[kind][i] * lam + 0.5);
    rec->depth = depth / (double)(b - a);
    rec->face = (psimp_index)f;
    rec->layer = (kind == PSIMP_SURFACE_GROUND && o->elevation_degrees > 0.0) ? 0 : 1;
    return 1;
}

static void psimp__svg_mesh_faces(psimp_svg_writer *w, const psimp_mesh *m, const psimp__svg_view *vw,
                                  const psimp__svg_mface *recs, size_t n, const double map[3],
                                  const psimp_svg_options *o)
{
    size_t i, k;
    double s[3];
    psimp__svg_puts(w, "<g stroke=\"#333\" stroke-linejoin=\"round\"");
    psimp__svg_attr(w, "stroke-width", 0.8 * o->stroke_px);
    psimp__svg_puts(w, ">\n");
    for (i = 0; i < n; ++i) {
        size_t f = recs[i].face;
        psimp__svg_puts(w, "<polygon fill=\"");
        psimp__svg_rgb(w, recs[i].rgb);
        psimp__svg_puts(w, "\" points=\"");
        for (k = m->face_offsets[f]; k < m->face_offsets[f + 1]; ++k) {
            psimp__svg_project(vw, m->positions + 3 * (size_t)m->face_indices[k], s);
            if (k > m->face_offsets[f]) psimp__svg_puts(w, " ");
            psimp__svg_num(w, map[0] + (s[0] - vw->s0[0]) * map[2]);
            psimp__svg_puts(w, ",");
            psimp__svg_num(w, map[1] + (vw->s1[1] - s[1]) * map[2]);
        }
        psimp__svg_puts(w, "\"/>\n");
    }
    psimp__svg_puts(w, "</g>\n");
}

static void psimp__svg_mesh_counts(psimp_svg_writer *w, const psimp_mesh *m, size_t drawn, double x, double y,
                                   double fs)
{
    size_t f, kinds[4] = {0, 0, 0, 0};
    for (f = 0; f < m->face_count; ++f) {
        int k = psimp__svg_face_kind(m, f);
        kinds[k >= 0 && k <= 3 ? k : 0]++;
    }
    psimp__svg_text_open(w, x, y, fs, NULL);
    psimp__svg_puts(w, "faces "); psimp__svg_uint(w, m->face_count);
    psimp__svg_puts(w, " (roof "); psimp__svg_uint(w, kinds[PSIMP_SURFACE_ROOF]);
    psimp__svg_puts(w, ", wall "); psimp__svg_uint(w, kinds[PSIMP_SURFACE_WALL]);
    psimp__svg_puts(w, ", ground "); psimp__svg_uint(w, kinds[PSIMP_SURFACE_GROUND]);
    if (kinds[0]) { psimp__svg_puts(w, ", other "); psimp__svg_uint(w, kinds[0]); }
    psimp__svg_puts(w, ") \xc2\xb7 vertices "); psimp__svg_uint(w, m->vertex_count);
    psimp__svg_puts(w, " \xc2\xb7 drawn "); psimp__svg_uint(w, drawn);
    psimp__svg_puts(w, "</text>\n");
}

/* The sorted faces to draw; *out NULL with n 0 is fine. */
static psimp_result psimp__svg_mesh_records(const psimp_mesh *m, const psimp__svg_view *vw,
                                            const psimp_svg_options *o, psimp__svg_mface **out, size_t *n)
{
    psimp__svg_mface *recs;
    size_t f;
    psimp_result r;
    *out = NULL; *n = 0;
    if (m->face_count == 0) return PSIMP_OK;
    recs = PSIMP__CAST(psimp__svg_mface *, psimp__alloc_array(o->alloc_ctx, m->face_count, sizeof(psimp__svg_mface)));
    if (!recs) return PSIMP_ERR_OUT_OF_MEMORY;
    for (f = 0; f < m->face_count; ++f)
        if (psimp__svg_mface_make(m, vw, o, f, &recs[*n])) ++*n;
    r = psimp__sort(o->alloc_ctx, recs, *n, sizeof(psimp__svg_mface), psimp__svg_mface_cmp, NULL);
    if (r != PSIMP_OK) {
        psimp__free(o->alloc_ctx, recs, m->face_count * sizeof(psimp__svg_mface));
        *n = 0;
        return r;
    }
    *out = recs;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_svg_mesh_at(psimp_svg_writer *w, const psimp_mesh *mesh,
                                         double x, double y, double width, double height,
                                         const psimp_svg_options *opt)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp__svg_layout L;
    psimp__svg_view vw;
    psimp__svg_mface *recs = NULL;
    size_t n = 0;
    psimp_result r;
    double aw, ah, map[3], ex, ey;
    if ((r = psimp__svg_ready(w)) != PSIMP_OK) return r;
    if (!mesh || !psimp__isfinite(x) || !psimp__isfinite(y) || !(width > 0.0) || !(height > 0.0) ||
        !psimp__isfinite(width) || !psimp__isfinite(height))
        return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_check_mesh(mesh);
    if (r != PSIMP_OK) return r;
    psimp__svg_view_make(mesh, &o, &vw);
    r = psimp__svg_mesh_records(mesh, &vw, &o, &recs, &n);
    if (r == PSIMP_OK && o.progress && o.progress(o.progress_user, "svg", 0.0)) r = PSIMP_ERR_CANCELLED;
    if (r == PSIMP_OK) {
        L = psimp__svg_layout_for(width, &o, 0);
        aw = width - 2.0 * L.pad;
        ah = height - L.title_h - L.counts_h - 2.0 * L.pad;
        if (aw < 1.0) aw = 1.0;
        if (ah < 1.0) ah = 1.0;
        ex = vw.s1[0] - vw.s0[0]; ey = vw.s1[1] - vw.s0[1];
        map[2] = aw / ex < ah / ey ? aw / ex : ah / ey;
        map[0] = x + L.pad + 0.5 * (aw - ex * map[2]);
        map[1] = y + L.title_h + L.pad + 0.5 * (ah - ey * map[2]);
        psimp__svg_puts(w, "<g>\n");
        psimp__svg_title(w, &o, &L, x, y);
        psimp__svg_mesh_faces(w, mesh, &vw, recs, n, map, &o);
        if (o.draw_counts) psimp__svg_mesh_counts(w, mesh, n, x + L.pad, y + height - 0.55 * L.counts_h, 0.95 * L.fs);
        psimp__svg_puts(w, "</g>\n");
        r = w->status;
    }
    psimp__free(o.alloc_ctx, recs, mesh->face_count * sizeof(psimp__svg_mface));
    return r;
}

PSIMP_API double psimp_svg_mesh_height(const psimp_mesh *mesh, const psimp_svg_options *opt, double width_px)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp__svg_layout L;
    psimp__svg_view vw;
    double W = width_px > 0.0 && psimp__isfinite(width_px) ? width_px : o.width_px;
    if (!mesh || psimp__svg_check_mesh(mesh) != PSIMP_OK) return 0.0;
    L = psimp__svg_layout_for(W, &o, 0);
    psimp__svg_view_make(mesh, &o, &vw);
    return floor(L.title_h + 2.0 * L.pad + (W - 2.0 * L.pad) * (vw.s1[1] - vw.s0[1]) / (vw.s1[0] - vw.s0[0]) +
                 L.counts_h + 0.999);
}

PSIMP_API psimp_result psimp_svg_mesh(const psimp_mesh *mesh, const psimp_svg_options *opt,
                                      psimp_write_fn write, void *user)
{
    psimp_svg_options o = psimp__svg_opts(opt);
    psimp_svg_writer w;
    psimp_result r;
    double h;
    if (!mesh || !write) return PSIMP_ERR_INVALID_ARGUMENT;
    r = psimp__svg_check_mesh(mesh);
    if (r != PSIMP_OK) return r;
    h = psimp_svg_mesh_height(mesh, &o, o.width_px);
    r = psimp_svg_begin(&w, write, user, o.width_px, h);
    if (r == PSIMP_OK) r = psimp_svg_mesh_at(&w, mesh, 0.0, 0.0, o.width_px, h, &o);
    if (r == PSIMP_OK) r = psimp_svg_end(&w);
    return r;
}

#ifndef POLYSIMP_NO_STDIO
static int psimp__svg_file_write(void *user, const void *data, size_t size)
{
    return fwrite(data, 1, size, PSIMP__CAST(FILE *, user)) == size ? 0 : 1;
}

PSIMP_API psimp_result psimp_svg_partition_save(const char *path, const psimp_partition *p, const psimp_svg_options *opt)
{
    FILE *f;
    psimp_result r;
    if (!p || !path) return PSIMP_ERR_INVALID_ARGUMENT;
    f = fopen(path, "wb");
    if (!f) return PSIMP_ERR_IO;
    r = psimp_svg_partition(p, opt, psimp__svg_file_write, f);
    if (fclose(f) != 0 && r == PSIMP_OK) r = PSIMP_ERR_IO;
    return r;
}

PSIMP_API psimp_result psimp_svg_mesh_save(const char *path, const psimp_mesh *mesh, const psimp_svg_options *opt)
{
    FILE *f;
    psimp_result r;
    if (!mesh || !path) return PSIMP_ERR_INVALID_ARGUMENT;
    f = fopen(path, "wb");
    if (!f) return PSIMP_ERR_IO;
    r = psimp_svg_mesh(mesh, opt, psimp__svg_file_write, f);
    if (fclose(f) != 0 && r == PSIMP_OK) r = PSIMP_ERR_IO;
    return r;
}
#endif
