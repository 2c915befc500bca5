/* =========================================================================
 * >>kinetic   Kinetic partition of 2D segments (paper section 5)         [impl]
 * =========================================================================
 * 1. Box = bbox + margin; coordinates snapped to 2^-40 in a power-of-two frame. 2. Lines: by
 *    decreasing length each segment joins the lowest line within 2^-38 of both endpoints; nearly
 *    parallel lines take one exact class direction; members unite into disjoint pieces with two
 *    growing ends each. 3. A point on a line is a "cut" by another line (or by the perpendicular
 *    through an endpoint), ordered exactly. Ends walk a uniform grid lazily (not at all when every
 *    line is parallel); registrations pair them with what is in the cell; one heap in (time, end,
 *    line) order. An end at X = L x M stops iff M covers X then; every "covers" answer commits
 *    the covering end never to stop before X, so float ties cannot leave a dangling edge.
 * 4. Arrangement from the final extents (exact sorts along lines and around vertices), vertices
 *    numbered by their two lowest lines (grid and all-pairs agree bit for bit). 5. Vertices closer
 *    than 2^-36 (near-concurrency) are contracted cluster by cluster where that stays valid, the
 *    rest at finer thresholds down to 2^-52. Paper-silent choices: time ties go to the lower end
 *    index (at an L-junction one end passes); K counts per end. */

#define PSIMP__KIN_TOL (1.0 / 274877906944.0) /* 2^-38: collinearity tolerance, normalized */
#define PSIMP__KIN_CODE_STEP 0u
#define PSIMP__KIN_CODE_JOIN 0xFFFFFFFFu

typedef struct psimp__kin_cut { double cx, cy, mx, my; } psimp__kin_cut;
typedef struct psimp__kin_line {
    double px, py, dx, dy;     /* exact grid point and exact direction */
    double ux, uy, len;        /* float unit direction and |d| */
    psimp_index piece_first, piece_count;
} psimp__kin_line;
typedef struct psimp__kin_piece {
    psimp_index line;
    psimp__kin_cut lo, hi;     /* original extent, lo before hi along d */
    double speed_lo, speed_hi;
} psimp__kin_piece;
typedef struct psimp__kin_end {
    psimp_index line, start, stop, commit, exit_line, neighbour;
    int dir, alive, crossings;
    double s0, speed, s_exit, s_join;
    uint32_t step, pushed;     /* pushed: 1 exit event, 2 join event (scheduled one step ahead) */
    uint32_t cells[4];         /* cells of its previous stretch (+ 1, 0 = none): already registered */
} psimp__kin_end;
typedef struct psimp__kin_entry { psimp_index line, tag, next; } psimp__kin_entry;
typedef struct psimp__kin_event { double t; uint32_t end, code; } psimp__kin_event;
typedef struct psimp__kin_rec { psimp_index a, b; } psimp__kin_rec;

typedef struct psimp__kin {
    void *ac;
    size_t nseg, nlines, npieces, nends;
    psimp__kin_line *lines;
    psimp__kin_piece *pieces;
    psimp__kin_end *ends;
    double bx0, by0, bx1, by1;  /* snapped box, snapping frame */
    double scx, scy, ssc;       /* snapping frame: world = (scx, scy) + ssc * u, ssc a power of 2 */
    double ox, oy, osc;         /* snapping frame -> output frame: out = (o + osc * u) */
    /* grid */
    double gx0, gy0, cs, step;
    size_t gw, gh;
    psimp_index *cell_head;
    psimp_index *cell_dir;      /* line of the first entry; PSIMP_NONE once the cell holds two
                                   directions (until then nothing in it can meet anything) */
    psimp__kin_entry *entries;
    size_t nentries, centries;
    psimp_index *line_stamp;
    uint32_t stamp;
    /* heap and records */
    psimp__kin_event *heap;
    size_t nheap, cheap;
    psimp__kin_rec *recs;
    size_t nrecs, crecs;
    uint64_t *pairs;           /* hash set of the (end, line) events pushed, key + 1 (0 = empty) */
    size_t npairs, cpairs;
    int K;
    double thr;                /* third rule, normalized time; 0 = off */
    psimp_result err;
    size_t stopped;
} psimp__kin;

/* ---- cuts and positions along a line ---------------------------------------------------- */

/* A reference r < nlines is the cut of a line by line r; nlines + 2 p + (0 lo, 1 hi) the cut
 * by the perpendicular through an endpoint of piece p. */
static psimp__kin_cut psimp__kin_cut_of(const psimp__kin *k, psimp_index r)
{
    psimp__kin_cut c;
    if (r < k->nlines) {
        const psimp__kin_line *l = &k->lines[r];
        c.cx = l->px; c.cy = l->py; c.mx = l->dx; c.my = l->dy;
        return c;
    }
    r -= (psimp_index)k->nlines;
    return (r & 1u) ? k->pieces[r >> 1].hi : k->pieces[r >> 1].lo;
}
static int psimp__kin_order(const psimp__kin *k, psimp_index line, psimp_index a, psimp_index b)
{
    const psimp__kin_line *l = &k->lines[line];
    psimp__kin_cut ca, cb;
    psimp_vec2 p, d, c1, m1, c2, m2;
    if (a == b) return 0;
    ca = psimp__kin_cut_of(k, a);
    cb = psimp__kin_cut_of(k, b);
    p.x = l->px; p.y = l->py; d.x = l->dx; d.y = l->dy;
    c1.x = ca.cx; c1.y = ca.cy; m1.x = ca.mx; m1.y = ca.my;
    c2.x = cb.cx; c2.y = cb.cy; m2.x = cb.mx; m2.y = cb.my;
    return psimp_exact_line_order(p, d, c1, m1, c2, m2);
}
/* Float coordinate along the line (normalized units from its point P). */
static double psimp__kin_s(const psimp__kin *k, psimp_index line, psimp_index r)
{
    const psimp__kin_line *l = &k->lines[line];
    psimp__kin_cut c = psimp__kin_cut_of(k, r);
    double num = (c.cx - l->px) * c.my - (c.cy - l->py) * c.mx;
    double den = l->dx * c.my - l->dy * c.mx;
    return num / den * l->len;
}
static int psimp__kin_parallel(const psimp__kin *k, psimp_index a, psimp_index b)
{
    psimp_vec2 u, v;
    u.x = k->lines[a].dx; u.y = k->lines[a].dy;
    v.x = k->lines[b].dx; v.y = k->lines[b].dy;
    return psimp_exact_cross_sign(u, v) == 0;
}
/* The time at which end e reaches the cut r of its line: the one deterministic function. */
static double psimp__kin_time(const psimp__kin *k, psimp_index e, psimp_index r)
{
    const psimp__kin_end *en = &k->ends[e];
    double ds = fabs(psimp__kin_s(k, en->line, r) - en->s0);
    if (ds < 1e-9 && psimp__kin_order(k, en->line, r, en->start) == 0) return 0.0;
    return ds / en->speed;
}
/* Sign of (a - b) in the direction of end e. */
static int psimp__kin_ahead(const psimp__kin *k, psimp_index e, psimp_index a, psimp_index b)
{
    return k->ends[e].dir * psimp__kin_order(k, k->ends[e].line, a, b);
}

/* ---- heap and records ------------------------------------------------------------------- */

static int psimp__kin_less(const psimp__kin_event *a, const psimp__kin_event *b)
{
    if (a->t != b->t) return a->t < b->t;
    if (a->end != b->end) return a->end < b->end;
    return a->code < b->code;
}
static void psimp__kin_push(psimp__kin *k, double t, psimp_index end, uint32_t code)
{
    psimp__kin_event ev;
    size_t i;
    if (k->err != PSIMP_OK) return;
    if (PSIMP__GROW(k->ac, k->heap, k->cheap, k->nheap + 1) != PSIMP_OK) { k->err = PSIMP_ERR_OUT_OF_MEMORY; return; }
    ev.t = t; ev.end = end; ev.code = code;
    i = k->nheap++;
    while (i > 0 && psimp__kin_less(&ev, &k->heap[(i - 1) / 4])) { /* 4-ary: half the depth */
        k->heap[i] = k->heap[(i - 1) / 4];
        i = (i - 1) / 4;
    }
    k->heap[i] = ev;
}
static psimp__kin_event psimp__kin_pop(psimp__kin *k)
{
    psimp__kin_event top = k->heap[0], last = k->heap[--k->nheap];
    size_t i = 0, n = k->nheap, c, j, m;
    while ((c = 4 * i + 1) < n) {
        m = c;
        for (j = c + 1; j < c + 4 && j < n; ++j)
            if (psimp__kin_less(&k->heap[j], &k->heap[m])) m = j;
        if (!psimp__kin_less(&k->heap[m], &last)) break;
        k->heap[i] = k->heap[m];
        i = m;
    }
    if (n > 0) k->heap[i] = last;
    return top;
}
/* Inserts (end, line) in the set of scheduled crossings; returns 1 when it was not there. An
 * (end, line) pair is scheduled at most once, so every crossing is processed exactly once. */
static int psimp__kin_pair_new(psimp__kin *k, psimp_index e, psimp_index m)
{
    uint64_t key = (((uint64_t)e << 32) | (uint64_t)m) + 1u;
    size_t h, i;
    if (k->err != PSIMP_OK) return 0;
    if (2 * (k->npairs + 1) > k->cpairs) { /* rehash at half load */
        size_t nc = k->cpairs ? 2 * k->cpairs : 1024, j;
        uint64_t *nk = PSIMP__CAST(uint64_t *, psimp__calloc_array(k->ac, nc, sizeof(uint64_t)));
        if (!nk) { k->err = PSIMP_ERR_OUT_OF_MEMORY; return 0; }
        for (j = 0; j < k->cpairs; ++j)
            if (k->pairs[j]) {
                h = (size_t)((k->pairs[j] * 0x9E3779B97F4A7C15ull) >> 17) & (nc - 1);
                while (nk[h]) h = (h + 1) & (nc - 1);
                nk[h] = k->pairs[j];
            }
        psimp__free(k->ac, k->pairs, k->cpairs * sizeof(uint64_t));
        k->pairs = nk; k->cpairs = nc;
    }
    h = (size_t)((key * 0x9E3779B97F4A7C15ull) >> 17) & (k->cpairs - 1);
    for (i = 0; i < k->cpairs; ++i, h = (h + 1) & (k->cpairs - 1)) {
        if (k->pairs[h] == key) return 0;
        if (!k->pairs[h]) { k->pairs[h] = key; k->npairs++; return 1; }
    }
    return 0;
}
static void psimp__kin_record(psimp__kin *k, psimp_index a, psimp_index b)
{
    if (k->err != PSIMP_OK) return;
    if (k->nrecs >= 0x7FFFFFF0u) { k->err = PSIMP_ERR_TOO_LARGE; return; }
    if (PSIMP__GROW(k->ac, k->recs, k->crecs, k->nrecs + 1) != PSIMP_OK) { k->err = PSIMP_ERR_OUT_OF_MEMORY; return; }
    k->recs[k->nrecs].a = a < b ? a : b;
    k->recs[k->nrecs].b = a < b ? b : a;
    k->nrecs++;
}

/* ---- coverage ---------------------------------------------------------------------------- */

/* Has end b passed the cut r of its line before the key (t, e), and not stopped before it?
 * A yes is a commitment: b may not stop before r afterwards. */
static int psimp__kin_passed(psimp__kin *k, psimp_index b, psimp_index r, double t, psimp_index e)
{
    psimp__kin_end *en = &k->ends[b];
    double tb = psimp__kin_time(k, b, r);
    if (!(tb < t || (tb == t && b < e))) return 0;
    if (!en->alive) return psimp__kin_ahead(k, b, en->stop, r) >= 0;
    if (en->commit == PSIMP_NONE || psimp__kin_ahead(k, b, r, en->commit) > 0) en->commit = r;
    return 1;
}
/* Does line m cover its cut by line l at the key (t, e)? */
static int psimp__kin_covers(psimp__kin *k, psimp_index m, psimp_index l, double t, psimp_index e)
{
    const psimp__kin_line *ln = &k->lines[m];
    psimp_index lo = 0, hi, base, pc, pf;
    int olo, ohi;
    if (m < 4) return 1; /* box sides */
    pf = ln->piece_first; pc = ln->piece_count;
    if (pc == 0) return 0;
    base = (psimp_index)k->nlines;
    hi = pc;
    while (lo < hi) { /* first piece whose hi end is not before the cut */
        psimp_index mid = lo + (hi - lo) / 2;
        if (psimp__kin_order(k, m, base + 2 * (pf + mid) + 1, l) < 0) lo = mid + 1; else hi = mid;
    }
    if (lo < pc) {
        psimp_index p = pf + lo;
        olo = psimp__kin_order(k, m, l, base + 2 * p);
        ohi = psimp__kin_order(k, m, l, base + 2 * p + 1);
        if (olo > 0 && ohi < 0) return 1;
        if (ohi == 0) return psimp__kin_passed(k, 2 * p + 1, l, t, e);
        if (psimp__kin_passed(k, 2 * p, l, t, e)) return 1;
        if (olo == 0 || lo == 0) return 0;
        return psimp__kin_passed(k, 2 * (p - 1) + 1, l, t, e);
    }
    return psimp__kin_passed(k, 2 * (pf + pc - 1) + 1, l, t, e);
}

/* ---- grid registration ------------------------------------------------------------------- */

/* Pushes the event of end e at its cut by line m, if e is alive and the cut lies ahead. */
static void psimp__kin_try_push(psimp__kin *k, psimp_index e, psimp_index m)
{
    const psimp__kin_end *en = &k->ends[e];
    const psimp__kin_line *a, *b;
    double s;
    if (!en->alive || m == en->line || psimp__kin_parallel(k, en->line, m)) return;
    if (psimp__kin_ahead(k, e, m, en->start) < 0) return;
    a = &k->lines[en->line]; b = &k->lines[m];
    if (fabs(a->ux * b->uy - a->uy * b->ux) > 1e-4) { /* well conditioned: drop cuts beyond the box */
        s = psimp__kin_s(k, en->line, m);
        if (en->dir * (s - en->s_exit) > 1e-7) return;
    }
    if (psimp__kin_pair_new(k, e, m)) psimp__kin_push(k, psimp__kin_time(k, e, m), e, (uint32_t)m + 1u);
}
/* Original pieces that cross or touch: record or schedule the time-zero events. */
static void psimp__kin_pair_pieces(psimp__kin *k, psimp_index pa, psimp_index pb)
{
    psimp_index la = k->pieces[pa].line, lb = k->pieces[pb].line, base = (psimp_index)k->nlines;
    int a0, a1, b0, b1;
    if (psimp__kin_parallel(k, la, lb)) return;
    a0 = psimp__kin_order(k, la, lb, base + 2 * pa); a1 = psimp__kin_order(k, la, lb, base + 2 * pa + 1);
    if (a0 < 0 || a1 > 0) return;
    b0 = psimp__kin_order(k, lb, la, base + 2 * pb); b1 = psimp__kin_order(k, lb, la, base + 2 * pb + 1);
    if (b0 < 0 || b1 > 0) return;
    if (a0 > 0 && a1 < 0 && b0 > 0 && b1 < 0) { psimp__kin_record(k, la, lb); return; }
    if (a0 == 0 && psimp__kin_pair_new(k, 2 * pa, lb)) psimp__kin_push(k, 0.0, 2 * pa, (uint32_t)lb + 1u);
    if (a1 == 0 && psimp__kin_pair_new(k, 2 * pa + 1, lb)) psimp__kin_push(k, 0.0, 2 * pa + 1, (uint32_t)lb + 1u);
    if (b0 == 0 && psimp__kin_pair_new(k, 2 * pb, la)) psimp__kin_push(k, 0.0, 2 * pb, (uint32_t)la + 1u);
    if (b1 == 0 && psimp__kin_pair_new(k, 2 * pb + 1, la)) psimp__kin_push(k, 0.0, 2 * pb + 1, (uint32_t)la + 1u);
}
/* Does the intersection of lines a and b (float estimate) lie in cell c, up to a margin? Pairs
 * are only scheduled from the cell of their intersection: both lines register that cell when both
 * reach the point. Ill-conditioned pairs (nearly parallel) are never filtered. */
static int psimp__kin_in_cell(const psimp__kin *k, size_t c, psimp_index a, psimp_index b)
{
    const psimp__kin_line *la = &k->lines[a], *lb = &k->lines[b];
    double den = la->ux * lb->uy - la->uy * lb->ux, t, x, y, x0, y0, m = 1e-9;
    size_t i = c % k->gw, j = c / k->gw;
    if (fabs(den) < 1e-4) return 1;
    t = ((lb->px - la->px) * lb->uy - (lb->py - la->py) * lb->ux) / den;
    x = la->px + t * la->ux; y = la->py + t * la->uy;
    x0 = k->gx0 + (double)i * k->cs; y0 = k->gy0 + (double)j * k->cs;
    if ((i > 0 && x < x0 - m) || (i + 1 < k->gw && x > x0 + k->cs + m)) return 0;
    if ((j > 0 && y < y0 - m) || (j + 1 < k->gh && y > y0 + k->cs + m)) return 0;
    return 1;
}
/* Registers (line, tag) in cell c and pairs it with everything already there. Tags below
 * 2 npieces are ends, above them original pieces. */
static void psimp__kin_register(psimp__kin *k, size_t c, psimp_index line, psimp_index tag)
{
    psimp_index q, h = k->cell_head[c], nend = (psimp_index)k->nends;
    if (h != PSIMP_NONE && k->entries[h].line == line && k->entries[h].tag == tag) return;
    if (h == PSIMP_NONE) k->cell_dir[c] = line;
    else if (k->cell_dir[c] != PSIMP_NONE && !psimp__kin_parallel(k, k->cell_dir[c], line)) k->cell_dir[c] = PSIMP_NONE;
    /* a cell of parallel lines only (all parallel input, long parallel rays) needs no pairing */
    for (q = k->cell_dir[c] == PSIMP_NONE ? h : PSIMP_NONE; q != PSIMP_NONE; q = k->entries[q].next) {
        psimp_index m = k->entries[q].line, t = k->entries[q].tag;
        if (m == line || !psimp__kin_in_cell(k, c, line, m)) continue;
        if (tag >= nend && t >= nend) { psimp__kin_pair_pieces(k, tag - nend, t - nend); continue; }
        if (tag < nend && k->line_stamp[m] != k->stamp) {
            k->line_stamp[m] = k->stamp;
            psimp__kin_try_push(k, tag, m);
        }
        if (t < nend) psimp__kin_try_push(k, t, line);
    }
    if (k->err != PSIMP_OK) return;
    if (k->nentries >= 0xFFFFFFF0u) { k->err = PSIMP_ERR_TOO_LARGE; return; }
    if (PSIMP__GROW(k->ac, k->entries, k->centries, k->nentries + 1) != PSIMP_OK) { k->err = PSIMP_ERR_OUT_OF_MEMORY; return; }
    k->entries[k->nentries].line = line;
    k->entries[k->nentries].tag = tag;
    k->entries[k->nentries].next = h;
    k->cell_head[c] = (psimp_index)k->nentries++;
}
/* Registers the stretch [s_a, s_b] of a line (float coordinates) in every cell its slightly
 * inflated bounding box touches. */
static void psimp__kin_register_stretch(psimp__kin *k, psimp_index line, double sa, double sb, psimp_index tag)
{
    const psimp__kin_line *l = &k->lines[line];
    double xa = l->px + l->ux * sa, ya = l->py + l->uy * sa, xb = l->px + l->ux * sb, yb = l->py + l->uy * sb;
    double eps = 1e-9, x0, x1, y0, y1;
    long i0, i1, j0, j1, i, j;
    x0 = (xa < xb ? xa : xb) - eps; x1 = (xa < xb ? xb : xa) + eps;
    y0 = (ya < yb ? ya : yb) - eps; y1 = (ya < yb ? yb : ya) + eps;
    i0 = (long)floor((x0 - k->gx0) / k->cs); i1 = (long)floor((x1 - k->gx0) / k->cs);
    j0 = (long)floor((y0 - k->gy0) / k->cs); j1 = (long)floor((y1 - k->gy0) / k->cs);
    if (i0 < 0) i0 = 0;
    if (j0 < 0) j0 = 0;
    if (i1 >= (long)k->gw) i1 = (long)k->gw - 1;
    if (j1 >= (long)k->gh) j1 = (long)k->gh - 1;
    if (++k->stamp == 0) { /* wrapped after 2^32 stretches: forget the old stamps */
        memset(k->line_stamp, 0, k->nlines * sizeof(psimp_index));
        k->stamp = 1;
    }
    if (tag < (psimp_index)k->nends) { /* a growing end: skip the cells of its previous stretch */
        uint32_t *prev = k->ends[tag].cells, now[4] = {0, 0, 0, 0};
        int nn = 0;
        for (j = j0; j <= j1; ++j)
            for (i = i0; i <= i1; ++i) {
                uint32_t c = (uint32_t)((size_t)j * k->gw + (size_t)i) + 1u;
                if (c != prev[0] && c != prev[1] && c != prev[2] && c != prev[3])
                    psimp__kin_register(k, (size_t)c - 1u, line, tag);
                if (nn < 4) now[nn++] = c;
            }
        memcpy(prev, now, sizeof(now));
        return;
    }
    for (j = j0; j <= j1; ++j)
        for (i = i0; i <= i1; ++i) psimp__kin_register(k, (size_t)j * k->gw + (size_t)i, line, tag);
}

/* ---- events ------------------------------------------------------------------------------ */

static void psimp__kin_stop(psimp__kin *k, psimp_index e, psimp_index at)
{
    k->ends[e].alive = 0;
    k->ends[e].stop = at;
    k->stopped++;
}
/* One step of end e: registers the next stretch of its ray, schedules the following step. */
static void psimp__kin_step(psimp__kin *k, psimp_index e)
{
    psimp__kin_end *en = &k->ends[e];
    double sa = en->s0 + en->dir * (double)en->step * k->step, sb = sa + en->dir * k->step;
    double ahead = sb + en->dir * k->step;
    int last = en->dir * (sb - en->s_exit) >= 0.0;
    /* the box and the next piece get their events one step before the walk gets there, which
     * keeps the heap small */
    if (!(en->pushed & 1u) && en->dir * (ahead - en->s_exit) >= 0.0) {
        en->pushed |= 1u;
        psimp__kin_push(k, psimp__kin_time(k, e, en->exit_line), e, en->exit_line + 1u);
    }
    if (en->neighbour != PSIMP_NONE && !(en->pushed & 2u) && en->dir * (ahead - en->s_join) >= 0.0) {
        en->pushed |= 2u;
        psimp__kin_push(k, psimp__kin_time(k, e, k->ends[en->neighbour].start), e, PSIMP__KIN_CODE_JOIN);
    }
    if (last) sb = en->s_exit;
    psimp__kin_register_stretch(k, en->line, sa, sb, e);
    en->step++;
    if (!last) psimp__kin_push(k, (double)en->step * k->step / en->speed, e, PSIMP__KIN_CODE_STEP);
}
/* Paper's third rule: is the next intersection beyond the cut x within the threshold? */
static int psimp__kin_next_close(psimp__kin *k, psimp_index e, psimp_index x, double t)
{
    psimp__kin_end *en = &k->ends[e];
    const psimp__kin_line *l = &k->lines[en->line];
    double sx = psimp__kin_s(k, en->line, x), reach = k->thr * en->speed, sy;
    double xa, ya, xb, yb, eps = 1e-9;
    long i0, i1, j0, j1, i, j;
    psimp_index q;
    if (en->dir * (en->s_exit - sx) < reach) return 1;
    xa = l->px + l->ux * sx; ya = l->py + l->uy * sx;
    xb = xa + en->dir * l->ux * reach; yb = ya + en->dir * l->uy * reach;
    i0 = (long)floor(((xa < xb ? xa : xb) - eps - k->gx0) / k->cs);
    i1 = (long)floor(((xa < xb ? xb : xa) + eps - k->gx0) / k->cs);
    j0 = (long)floor(((ya < yb ? ya : yb) - eps - k->gy0) / k->cs);
    j1 = (long)floor(((ya < yb ? yb : ya) + eps - k->gy0) / k->cs);
    if (i0 < 0) i0 = 0;
    if (j0 < 0) j0 = 0;
    if (i1 >= (long)k->gw) i1 = (long)k->gw - 1;
    if (j1 >= (long)k->gh) j1 = (long)k->gh - 1;
    for (j = j0; j <= j1; ++j)
        for (i = i0; i <= i1; ++i)
            for (q = k->cell_head[(size_t)j * k->gw + (size_t)i]; q != PSIMP_NONE; q = k->entries[q].next) {
                psimp_index m = k->entries[q].line;
                if (m == en->line || m == x || psimp__kin_parallel(k, en->line, m)) continue;
                if (psimp__kin_ahead(k, e, m, x) <= 0) continue;
                sy = psimp__kin_s(k, en->line, m);
                if (en->dir * (sy - sx) >= reach) continue;
                if (psimp__kin_covers(k, m, en->line, t, e)) return 1;
            }
    return 0;
}
/* End e reaches its cut by line m at time t. */
static void psimp__kin_event_cross(psimp__kin *k, psimp_index e, psimp_index m, double t)
{
    psimp__kin_end *en = &k->ends[e];
    psimp_index l = en->line;
    if (!en->alive) { /* only record: an event that float time ordered after the stop */
        if (psimp__kin_ahead(k, e, en->stop, m) >= 0 && psimp__kin_covers(k, m, l, t, e)) psimp__kin_record(k, l, m);
        return;
    }
    if (en->neighbour != PSIMP_NONE && psimp__kin_passed(k, en->neighbour, m, t, e)) {
        psimp__kin_stop(k, e, m); /* joined the next piece of its own line */
        return;
    }
    if (m < 4) { psimp__kin_record(k, l, m); psimp__kin_stop(k, e, m); return; }
    if (!psimp__kin_covers(k, m, l, t, e)) return;
    psimp__kin_record(k, l, m);
    if (en->commit != PSIMP_NONE && psimp__kin_ahead(k, e, m, en->commit) < 0) return;
    if (en->crossings > 0) { en->crossings--; return; }
    if (k->thr > 0.0 && psimp__kin_next_close(k, e, m, t)) return;
    psimp__kin_stop(k, e, m);
}

static psimp_result psimp__kin_run(psimp__kin *k, const psimp_kinetic_options *o)
{
    psimp__kin_event ev, last;
    size_t count = 0;
    psimp_index e;
    last.t = -1.0; last.end = PSIMP_NONE; last.code = 0;
    while (k->nheap > 0 && k->err == PSIMP_OK) {
        ev = psimp__kin_pop(k);
        if (ev.t == last.t && ev.end == last.end && ev.code == last.code) continue; /* duplicate */
        last = ev;
        e = ev.end;
        if ((++count & 4095u) == 0 && o->progress &&
            o->progress(o->progress_user, "kinetic", 0.9 * (double)k->stopped / (double)(k->nends ? k->nends : 1)))
            return PSIMP_ERR_CANCELLED;
        if (ev.code == PSIMP__KIN_CODE_STEP) {
            if (k->ends[e].alive) psimp__kin_step(k, e);
        } else if (ev.code == PSIMP__KIN_CODE_JOIN) {
            if (k->ends[e].alive) psimp__kin_stop(k, e, k->ends[k->ends[e].neighbour].start);
        } else {
            psimp__kin_event_cross(k, e, (psimp_index)(ev.code - 1u), ev.t);
        }
    }
    return k->err;
}

/* ---- set-up: frame, lines, pieces, ends, grid ------------------------------------------- */

typedef struct psimp__kin_hslot { int32_t ti, ci; psimp_index head; } psimp__kin_hslot;
typedef struct psimp__kin_group {
    size_t cap;                 /* hash slots (power of two) */
    psimp__kin_hslot *slots;
    psimp_index *next;          /* chain of provisional lines */
    double *geo;                /* per provisional line: px py ux uy theta c */
    psimp_index *rep;           /* representative segment, PSIMP_NONE for the box sides */
    size_t count;
} psimp__kin_group;

#define PSIMP__KIN_HASH_STEP 1e-7

static size_t psimp__kin_hash(int32_t ti, int32_t ci, size_t cap)
{
    uint64_t key = ((uint64_t)(uint32_t)ti << 32) | (uint64_t)(uint32_t)ci;
    return (size_t)((key * 0x9E3779B97F4A7C15ull) >> 20) & (cap - 1);
}
static psimp__kin_hslot *psimp__kin_slot(psimp__kin_group *g, int32_t ti, int32_t ci)
{
    size_t h = psimp__kin_hash(ti, ci, g->cap), n;
    for (n = 0; n < g->cap; ++n, h = (h + 1) & (g->cap - 1)) {
        psimp__kin_hslot *s = &g->slots[h];
        if (s->head == PSIMP_NONE || (s->ti == ti && s->ci == ci)) return s;
    }
    return NULL; /* never: the table is at most a quarter full */
}
/* Canonical angle in [0, pi) and offset of the line through p with direction u (unit). */
static void psimp__kin_theta_c(double px, double py, double ux, double uy, double *theta, double *c)
{
    if (uy < 0.0 || (uy == 0.0 && ux < 0.0)) { ux = -ux; uy = -uy; }
    *theta = atan2(uy, ux);
    if (*theta >= 3.141592653589793) *theta = 0.0;
    *c = -uy * px + ux * py;
}
static void psimp__kin_group_add(psimp__kin_group *g, double px, double py, double ux, double uy, psimp_index rep)
{
    double *q = g->geo + 6 * g->count;
    psimp__kin_hslot *s;
    q[0] = px; q[1] = py; q[2] = ux; q[3] = uy;
    psimp__kin_theta_c(px, py, ux, uy, &q[4], &q[5]);
    g->rep[g->count] = rep;
    s = psimp__kin_slot(g, (int32_t)floor(q[4] / PSIMP__KIN_HASH_STEP), (int32_t)floor(q[5] / PSIMP__KIN_HASH_STEP));
    if (s->head == PSIMP_NONE) {
        s->ti = (int32_t)floor(q[4] / PSIMP__KIN_HASH_STEP);
        s->ci = (int32_t)floor(q[5] / PSIMP__KIN_HASH_STEP);
    }
    g->next[g->count] = s->head;
    s->head = (psimp_index)g->count;
    g->count++;
}
/* Lowest provisional line within the tolerance of both endpoints of segment q (x0 y0 x1 y1). */
static psimp_index psimp__kin_group_find(psimp__kin_group *g, const double *q)
{
    double dx = q[2] - q[0], dy = q[3] - q[1], len = sqrt(dx * dx + dy * dy), th, c, w, wc, th2, c2;
    psimp_index best = PSIMP_NONE, l;
    int pass;
    int32_t ti, ci;
    psimp__kin_theta_c(q[0], q[1], dx / len, dy / len, &th, &c);
    w = 2.0 * PSIMP__KIN_TOL / len + 1e-15;
    if (w > 1e-6) w = 1e-6;
    wc = PSIMP__KIN_TOL + 2.0 * w + 1e-15;
    for (pass = 0; pass < 3; ++pass) {
        th2 = th; c2 = c;
        if (pass == 1) { if (th - w >= 0.0) continue; th2 = th + 3.141592653589793; c2 = -c; }
        if (pass == 2) { if (th + w < 3.141592653589793) continue; th2 = th - 3.141592653589793; c2 = -c; }
        for (ti = (int32_t)floor((th2 - w) / PSIMP__KIN_HASH_STEP); ti <= (int32_t)floor((th2 + w) / PSIMP__KIN_HASH_STEP); ++ti)
            for (ci = (int32_t)floor((c2 - wc) / PSIMP__KIN_HASH_STEP); ci <= (int32_t)floor((c2 + wc) / PSIMP__KIN_HASH_STEP); ++ci) {
                psimp__kin_hslot *s = psimp__kin_slot(g, ti, ci);
                if (!s || s->head == PSIMP_NONE) continue;
                for (l = s->head; l != PSIMP_NONE; l = g->next[l]) {
                    const double *p = g->geo + 6 * l;
                    double d0 = -p[3] * (q[0] - p[0]) + p[2] * (q[1] - p[1]);
                    double d1 = -p[3] * (q[2] - p[0]) + p[2] * (q[3] - p[1]);
                    if (fabs(d0) <= PSIMP__KIN_TOL && fabs(d1) <= PSIMP__KIN_TOL && l < best) best = l;
                }
            }
    }
    return best;
}

typedef struct psimp__kin_iv { psimp__kin_cut lo, hi; double slo, shi; } psimp__kin_iv;
typedef struct psimp__kin_lensort { double len; psimp_index seg; } psimp__kin_lensort;
typedef struct psimp__kin_ivctx { const psimp__kin_line *line; } psimp__kin_ivctx;

static int psimp__kin_cmp_len(const void *a, const void *b, void *ctx)
{
    const psimp__kin_lensort *x = PSIMP__CAST(const psimp__kin_lensort *, a), *y = PSIMP__CAST(const psimp__kin_lensort *, b);
    (void)ctx;
    if (x->len != y->len) return x->len > y->len ? -1 : 1;
    return x->seg < y->seg ? -1 : (x->seg > y->seg);
}
static int psimp__kin_cut_cmp(const psimp__kin_line *l, const psimp__kin_cut *a, const psimp__kin_cut *b)
{
    psimp_vec2 p, d, c1, m1, c2, m2;
    p.x = l->px; p.y = l->py; d.x = l->dx; d.y = l->dy;
    c1.x = a->cx; c1.y = a->cy; m1.x = a->mx; m1.y = a->my;
    c2.x = b->cx; c2.y = b->cy; m2.x = b->mx; m2.y = b->my;
    return psimp_exact_line_order(p, d, c1, m1, c2, m2);
}
static int psimp__kin_cmp_iv(const void *a, const void *b, void *ctx)
{
    const psimp__kin_ivctx *c = PSIMP__CAST(const psimp__kin_ivctx *, ctx);
    const psimp__kin_iv *x = PSIMP__CAST(const psimp__kin_iv *, a), *y = PSIMP__CAST(const psimp__kin_iv *, b);
    return psimp__kin_cut_cmp(c->line, &x->lo, &y->lo);
}

/* Scratch of the set-up, freed in one place. */
typedef struct psimp__kin_work {
    double *sn;                 /* 4 per segment: snapped normalized endpoints */
    psimp_index *seg_line;      /* final line of each segment, PSIMP_NONE when skipped */
    psimp_index *member_first, *members; /* segments of each line, ascending */
    psimp__kin_group g;
    psimp__kin_lensort *order;
    psimp_index *prov_final;
    psimp__kin_iv *iv;
} psimp__kin_work;

static void psimp__kin_work_free(void *ac, psimp__kin_work *w, size_t n)
{
    psimp__free(ac, w->sn, 4 * n * sizeof(double));
    psimp__free(ac, w->seg_line, n * sizeof(psimp_index));
    psimp__free(ac, w->member_first, (n + 5) * sizeof(psimp_index));
    psimp__free(ac, w->members, n * sizeof(psimp_index));
    psimp__free(ac, w->g.slots, w->g.cap * sizeof(psimp__kin_hslot));
    psimp__free(ac, w->g.next, (n + 4) * sizeof(psimp_index));
    psimp__free(ac, w->g.geo, 6 * (n + 4) * sizeof(double));
    psimp__free(ac, w->g.rep, (n + 4) * sizeof(psimp_index));
    psimp__free(ac, w->order, n * sizeof(psimp__kin_lensort));
    psimp__free(ac, w->prov_final, (n + 4) * sizeof(psimp_index));
    psimp__free(ac, w->iv, n * sizeof(psimp__kin_iv));
    memset(w, 0, sizeof(*w));
}

/* Groups the snapped segments into lines: box sides first (0..3), then by lowest member. */
static psimp_result psimp__kin_group_lines(psimp__kin *k, psimp__kin_work *w, size_t n, size_t *skipped)
{
    psimp__kin_group *g = &w->g;
    size_t i, nv = 0, cap = 64, nl;
    const double bx[4] = {k->bx0, k->bx1, k->bx1, k->bx0}, by[4] = {k->by0, k->by0, k->by1, k->by1};
    const double ux[4] = {1, 0, -1, 0}, uy[4] = {0, 1, 0, -1};
    psimp_result r;
    while (cap < 4 * (n + 4)) cap *= 2;
    g->cap = cap;
    g->slots = PSIMP__CAST(psimp__kin_hslot *, psimp__alloc_array(k->ac, cap, sizeof(psimp__kin_hslot)));
    g->next = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, n + 4, sizeof(psimp_index)));
    g->geo = PSIMP__CAST(double *, psimp__alloc_array(k->ac, 6 * (n + 4), sizeof(double)));
    g->rep = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, n + 4, sizeof(psimp_index)));
    w->prov_final = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, n + 4, sizeof(psimp_index)));
    w->order = PSIMP__CAST(psimp__kin_lensort *, psimp__alloc_array(k->ac, n, sizeof(psimp__kin_lensort)));
    if (!g->slots || !g->next || !g->geo || !g->rep || !w->prov_final || (n && !w->order))
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < cap; ++i) g->slots[i].head = PSIMP_NONE;
    for (i = 0; i < 4; ++i) psimp__kin_group_add(g, bx[i], by[i], ux[i], uy[i], PSIMP_NONE);
    for (i = 0; i < n; ++i) {
        const double *q = w->sn + 4 * i;
        w->seg_line[i] = PSIMP_NONE;
        if (q[0] == q[2] && q[1] == q[3]) { ++*skipped; continue; }
        w->order[nv].len = (q[2] - q[0]) * (q[2] - q[0]) + (q[3] - q[1]) * (q[3] - q[1]);
        w->order[nv].seg = (psimp_index)i;
        nv++;
    }
    r = psimp__sort(k->ac, w->order, nv, sizeof(psimp__kin_lensort), psimp__kin_cmp_len, NULL);
    if (r != PSIMP_OK) return r;
    for (i = 0; i < nv; ++i) {
        psimp_index s = w->order[i].seg, l;
        const double *q = w->sn + 4 * s;
        l = psimp__kin_group_find(g, q);
        if (l == PSIMP_NONE) {
            double dx = q[2] - q[0], dy = q[3] - q[1], len = sqrt(dx * dx + dy * dy);
            l = (psimp_index)g->count;
            psimp__kin_group_add(g, q[0], q[1], dx / len, dy / len, s);
        }
        w->seg_line[s] = l; /* provisional for now */
    }
    /* final numbering: box sides, then provisional lines by their lowest member */
    for (i = 0; i < g->count; ++i) w->prov_final[i] = i < 4 ? (psimp_index)i : PSIMP_NONE;
    nl = 4;
    for (i = 0; i < n; ++i) {
        psimp_index l = w->seg_line[i];
        if (l == PSIMP_NONE) continue;
        if (w->prov_final[l] == PSIMP_NONE) w->prov_final[l] = (psimp_index)nl++;
        w->seg_line[i] = w->prov_final[l];
    }
    k->nlines = nl;
    k->lines = PSIMP__CAST(psimp__kin_line *, psimp__calloc_array(k->ac, nl, sizeof(psimp__kin_line)));
    if (!k->lines) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < g->count; ++i) {
        psimp__kin_line *L = &k->lines[w->prov_final[i]];
        if (i < 4) {
            L->px = bx[i]; L->py = by[i];
            L->dx = bx[(i + 1) & 3] - bx[i]; L->dy = by[(i + 1) & 3] - by[i];
        } else {
            const double *q = w->sn + 4 * g->rep[i];
            L->px = q[0]; L->py = q[1]; L->dx = q[2] - q[0]; L->dy = q[3] - q[1];
        }
    }
    return PSIMP_OK;
}

/* Member lists, line orientation (along the first member), float directions. */
static psimp_result psimp__kin_members(psimp__kin *k, psimp__kin_work *w, size_t n)
{
    size_t i, nl = k->nlines;
    psimp_index *fill;
    w->member_first = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, n + 5, sizeof(psimp_index)));
    w->members = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, n, sizeof(psimp_index)));
    if (!w->member_first || (n && !w->members)) return PSIMP_ERR_OUT_OF_MEMORY;
    /* member_first has n + 5 >= nl + 1 slots; counts first, then prefix sums */
    for (i = 0; i < n; ++i)
        if (w->seg_line[i] != PSIMP_NONE) w->member_first[w->seg_line[i] + 1]++;
    for (i = 0; i < nl; ++i) w->member_first[i + 1] += w->member_first[i];
    fill = w->prov_final; /* reuse as cursor (n + 4 >= nl slots) */
    for (i = 0; i < nl; ++i) fill[i] = w->member_first[i];
    for (i = 0; i < n; ++i)
        if (w->seg_line[i] != PSIMP_NONE) w->members[fill[w->seg_line[i]]++] = (psimp_index)i;
    for (i = 0; i < nl; ++i) {
        psimp__kin_line *L = &k->lines[i];
        if (i >= 4) {
            const double *q = w->sn + 4 * w->members[w->member_first[i]];
            if (L->dx * (q[2] - q[0]) + L->dy * (q[3] - q[1]) < 0.0) { L->dx = -L->dx; L->dy = -L->dy; }
        }
        L->len = sqrt(L->dx * L->dx + L->dy * L->dy);
        L->ux = L->dx / L->len; L->uy = L->dy / L->len;
    }
    return PSIMP_OK;
}

/* Direction classes: a line whose direction is within d_L = 2^-38 / (extent of its members from
 * its point) of a class takes the class direction exactly (its members move by at most 2^-38), so
 * nearly parallel input (parallel in the world, not after snapping) is exactly parallel: rays of
 * one class never pair, cells of one class are skipped, all-parallel input needs no walk.
 * Classes are founded by the longest lines first (box sides first of all); float decisions,
 * deterministic, only a choice of representation: every later decision is exact on the result. */
typedef struct psimp__kin_cslot { int32_t ti; psimp_index head; } psimp__kin_cslot;
static int psimp__kin_class_find(const psimp__kin *k, const psimp__kin_cslot *sl, size_t cap, const psimp_index *next,
                                 psimp_index i, double dl)
{
    const psimp__kin_line *L = &k->lines[i];
    double th, c, w = dl + 1e-15;
    int pass;
    int32_t ti;
    psimp_index best = PSIMP_NONE;
    psimp__kin_theta_c(0.0, 0.0, L->ux, L->uy, &th, &c);
    for (pass = 0; pass < 3; ++pass) {
        double t2 = th;
        if (pass == 1) { if (th - w >= 0.0) continue; t2 = th + 3.141592653589793; }
        if (pass == 2) { if (th + w < 3.141592653589793) continue; t2 = th - 3.141592653589793; }
        for (ti = (int32_t)floor((t2 - w) / PSIMP__KIN_HASH_STEP); ti <= (int32_t)floor((t2 + w) / PSIMP__KIN_HASH_STEP); ++ti) {
            size_t h = psimp__kin_hash(ti, 0, cap), n;
            for (n = 0; n < cap && sl[h].head != PSIMP_NONE && sl[h].ti != ti; ++n) h = (h + 1) & (cap - 1);
            if (sl[h].head != PSIMP_NONE && sl[h].ti == ti) {
                psimp_index r;
                for (r = sl[h].head; r != PSIMP_NONE; r = next[r]) {
                    const psimp__kin_line *R = &k->lines[r];
                    if (fabs(L->ux * R->uy - L->uy * R->ux) <= dl && r < best) best = r;
                }
            }
        }
    }
    return (int)(best == PSIMP_NONE ? -1 : (long)best);
}
static void psimp__kin_class_add(const psimp__kin *k, psimp__kin_cslot *sl, size_t cap, psimp_index *next, psimp_index i)
{
    double th, c;
    size_t h;
    int32_t ti;
    psimp__kin_theta_c(0.0, 0.0, k->lines[i].ux, k->lines[i].uy, &th, &c);
    ti = (int32_t)floor(th / PSIMP__KIN_HASH_STEP);
    h = psimp__kin_hash(ti, 0, cap);
    while (sl[h].head != PSIMP_NONE && sl[h].ti != ti) h = (h + 1) & (cap - 1);
    sl[h].ti = ti;
    next[i] = sl[h].head;
    sl[h].head = i;
}
static psimp_result psimp__kin_classes(psimp__kin *k, const psimp__kin_work *w)
{
    size_t nl = k->nlines, cap = 64, i, j;
    psimp__kin_lensort *ord = PSIMP__CAST(psimp__kin_lensort *, psimp__alloc_array(k->ac, nl, sizeof(psimp__kin_lensort)));
    psimp__kin_cslot *sl;
    psimp_index *next = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nl, sizeof(psimp_index)));
    psimp_result r = PSIMP_OK;
    while (cap < 4 * nl) cap *= 2;
    sl = PSIMP__CAST(psimp__kin_cslot *, psimp__alloc_array(k->ac, cap, sizeof(psimp__kin_cslot)));
    if (!ord || !next || !sl) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < cap; ++i) sl[i].head = PSIMP_NONE;
    for (i = 0; i < nl; ++i) { /* extent of the members from the line's point */
        const psimp__kin_line *L = &k->lines[i];
        double ext = i < 4 ? 1e300 : 0.0;
        for (j = i < 4 ? 0 : w->member_first[i]; i >= 4 && j < w->member_first[i + 1]; ++j) {
            const double *q = w->sn + 4 * w->members[j];
            double a = fabs((q[0] - L->px) * L->ux + (q[1] - L->py) * L->uy), b = fabs((q[2] - L->px) * L->ux + (q[3] - L->py) * L->uy);
            ext = a > ext ? a : ext; ext = b > ext ? b : ext;
        }
        ord[i].len = ext; ord[i].seg = (psimp_index)i;
    }
    if ((r = psimp__sort(k->ac, ord, nl, sizeof(psimp__kin_lensort), psimp__kin_cmp_len, NULL)) != PSIMP_OK) goto done;
    for (i = 0; i < nl; ++i) {
        psimp_index l = ord[i].seg;
        psimp__kin_line *L = &k->lines[l];
        double dl = l < 4 ? 0.0 : PSIMP__KIN_TOL / (ord[i].len > 1e-300 ? ord[i].len : 1e-300);
        int c;
        if (dl > 1e-6) dl = 1e-6;
        c = l < 4 ? -1 : psimp__kin_class_find(k, sl, cap, next, l, dl);
        if (c < 0) { if (l < 2 || l >= 4) psimp__kin_class_add(k, sl, cap, next, l); continue; }
        {
            const psimp__kin_line *R = &k->lines[c];
            double sg = L->dx * R->dx + L->dy * R->dy < 0.0 ? -1.0 : 1.0;
            L->dx = sg * R->dx; L->dy = sg * R->dy;
            L->len = R->len; L->ux = sg * R->ux; L->uy = sg * R->uy;
        }
    }
done:
    psimp__free(k->ac, ord, nl * sizeof(psimp__kin_lensort));
    psimp__free(k->ac, next, nl * sizeof(psimp_index));
    psimp__free(k->ac, sl, cap * sizeof(psimp__kin_cslot));
    return r;
}

/* Unites the members of every line into disjoint pieces and creates their two ends. */
static psimp_result psimp__kin_pieces(psimp__kin *k, psimp__kin_work *w, size_t n, const double *speeds)
{
    size_t i, j, np = 0;
    psimp__kin_ivctx ctx;
    psimp_result r;
    w->iv = PSIMP__CAST(psimp__kin_iv *, psimp__alloc_array(k->ac, n, sizeof(psimp__kin_iv)));
    k->pieces = PSIMP__CAST(psimp__kin_piece *, psimp__alloc_array(k->ac, n, sizeof(psimp__kin_piece)));
    if (n && (!w->iv || !k->pieces)) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 4; i < k->nlines; ++i) {
        psimp__kin_line *L = &k->lines[i];
        size_t m = 0, b = w->member_first[i], e = w->member_first[i + 1];
        for (j = b; j < e; ++j) {
            psimp_index s = w->members[j];
            const double *q = w->sn + 4 * s;
            psimp__kin_iv *v = &w->iv[m];
            double sp = speeds ? speeds[s] : 1.0;
            int o;
            v->lo.cx = q[0]; v->lo.cy = q[1]; v->hi.cx = q[2]; v->hi.cy = q[3];
            v->lo.mx = v->hi.mx = -L->dy; v->lo.my = v->hi.my = L->dx;
            v->slo = v->shi = sp;
            o = psimp__kin_cut_cmp(L, &v->lo, &v->hi);
            if (o == 0) continue; /* shorter than the tolerance across the line: a point */
            if (o > 0) { psimp__kin_cut t = v->lo; v->lo = v->hi; v->hi = t; }
            m++;
        }
        ctx.line = L;
        r = psimp__sort(k->ac, w->iv, m, sizeof(psimp__kin_iv), psimp__kin_cmp_iv, &ctx);
        if (r != PSIMP_OK) return r;
        L->piece_first = (psimp_index)np;
        for (j = 0; j < m; ++j) {
            psimp__kin_iv *v = &w->iv[j];
            psimp__kin_piece *p = &k->pieces[np - (np > L->piece_first ? 1 : 0)];
            if (np > L->piece_first && psimp__kin_cut_cmp(L, &v->lo, &p->hi) <= 0) {
                if (psimp__kin_cut_cmp(L, &v->hi, &p->hi) > 0) { p->hi = v->hi; p->speed_hi = v->shi; }
                continue;
            }
            p = &k->pieces[np++];
            p->line = (psimp_index)i; p->lo = v->lo; p->hi = v->hi; p->speed_lo = v->slo; p->speed_hi = v->shi;
        }
        L->piece_count = (psimp_index)np - L->piece_first;
    }
    k->npieces = np;
    k->nends = 2 * np;
    k->ends = PSIMP__CAST(psimp__kin_end *, psimp__calloc_array(k->ac, k->nends, sizeof(psimp__kin_end)));
    if (k->nends && !k->ends) return PSIMP_ERR_OUT_OF_MEMORY;
    return PSIMP_OK;
}

/* Exit side of the ray of end e: the nearest box side it leaves through. */
static psimp_index psimp__kin_exit(const psimp__kin *k, psimp_index e)
{
    const psimp__kin_end *en = &k->ends[e];
    const psimp__kin_line *L = &k->lines[en->line];
    double vx = en->dir * L->dx, vy = en->dir * L->dy;
    int out[4];
    psimp_index j, best = PSIMP_NONE;
    out[0] = vy < 0.0; out[1] = vx > 0.0; out[2] = vy > 0.0; out[3] = vx < 0.0;
    for (j = 0; j < 4; ++j) {
        if (!out[j]) continue;
        if (best == PSIMP_NONE || psimp__kin_ahead(k, e, j, best) < 0) best = j;
    }
    return best;
}
static void psimp__kin_init_ends(psimp__kin *k)
{
    size_t p;
    psimp_index base = (psimp_index)k->nlines;
    for (p = 0; p < k->npieces; ++p) {
        const psimp__kin_piece *pc = &k->pieces[p];
        const psimp__kin_line *L = &k->lines[pc->line];
        int side;
        for (side = 0; side < 2; ++side) {
            psimp_index e = (psimp_index)(2 * p + (size_t)side);
            psimp__kin_end *en = &k->ends[e];
            en->line = pc->line;
            en->dir = side ? 1 : -1;
            en->start = base + e;
            en->stop = en->commit = PSIMP_NONE;
            en->alive = 1;
            en->crossings = k->K;
            en->speed = side ? pc->speed_hi : pc->speed_lo;
            en->s0 = psimp__kin_s(k, pc->line, en->start);
            en->neighbour = PSIMP_NONE;
            if (!side && p > L->piece_first) en->neighbour = e - 1;
            if (side && p + 1 < (size_t)L->piece_first + L->piece_count) en->neighbour = e + 1;
        }
    }
    for (p = 0; p < k->nends; ++p) {
        psimp__kin_end *en = &k->ends[p];
        en->exit_line = psimp__kin_exit(k, (psimp_index)p);
        en->s_exit = psimp__kin_s(k, en->line, en->exit_line);
    }
}

/* All the lines parallel (one direction class): nothing can meet anything but the box and the
 * next piece of its own line, so no end walks the grid (that walk would cost O(n^1.5)); each end
 * gets its exit and join events at once, in the same (time, end, code) order as a walk. */
static psimp_result psimp__kin_start_parallel(psimp__kin *k)
{
    size_t e;
    for (e = 0; e < k->nends; ++e) {
        psimp__kin_end *en = &k->ends[e];
        en->pushed = 3u;
        psimp__kin_push(k, psimp__kin_time(k, (psimp_index)e, en->exit_line), (psimp_index)e, en->exit_line + 1u);
        if (en->neighbour != PSIMP_NONE)
            psimp__kin_push(k, psimp__kin_time(k, (psimp_index)e, k->ends[en->neighbour].start), (psimp_index)e,
                            PSIMP__KIN_CODE_JOIN);
    }
    return k->err;
}
/* Grid, original pieces in their cells, first events. */
static psimp_result psimp__kin_start(psimp__kin *k, size_t grid_max)
{
    double w = k->bx1 - k->bx0, h = k->by1 - k->by0, big = w > h ? w : h, sa, sb;
    size_t G = 1, cells, p, e;
    int one_dir;
    while (G * G < k->npieces && G < grid_max) G++;
    k->cs = big / (double)G;
    k->gw = (size_t)ceil(w / k->cs); k->gh = (size_t)ceil(h / k->cs);
    if (k->gw < 1) k->gw = 1;
    if (k->gh < 1) k->gh = 1;
    if (k->gw > G) k->gw = G;
    if (k->gh > G) k->gh = G;
    k->gx0 = k->bx0; k->gy0 = k->by0;
    k->step = 0.5 * k->cs;
    cells = k->gw * k->gh;
    k->cell_head = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, cells, sizeof(psimp_index)));
    k->cell_dir = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, cells, sizeof(psimp_index)));
    k->line_stamp = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, k->nlines, sizeof(psimp_index)));
    if (!k->cell_head || !k->cell_dir || !k->line_stamp) return PSIMP_ERR_OUT_OF_MEMORY;
    for (p = 0; p < cells; ++p) k->cell_head[p] = PSIMP_NONE;
    /* typical sizes up front: fewer regrowth copies (everything still grows on demand) */
    if (PSIMP__GROW(k->ac, k->heap, k->cheap, 4 * k->nends + 16) != PSIMP_OK ||
        PSIMP__GROW(k->ac, k->entries, k->centries, 4 * k->nends + 16) != PSIMP_OK)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (p = 5, one_dir = 1; p < k->nlines && one_dir; ++p) one_dir = psimp__kin_parallel(k, 4, (psimp_index)p);
    if (one_dir) return psimp__kin_start_parallel(k);
    for (p = 0; p < k->npieces && k->err == PSIMP_OK; ++p) {
        psimp_index l = k->pieces[p].line, base = (psimp_index)k->nlines;
        double s0 = psimp__kin_s(k, l, base + 2 * (psimp_index)p), s1 = psimp__kin_s(k, l, base + 2 * (psimp_index)p + 1);
        size_t i, steps = (size_t)ceil((s1 - s0) / k->step);
        if (steps < 1) steps = 1;
        for (i = 0; i < steps && k->err == PSIMP_OK; ++i) {
            sa = s0 + (double)i * k->step;
            sb = i + 1 == steps ? s1 : sa + k->step;
            psimp__kin_register_stretch(k, l, sa, sb, (psimp_index)(k->nends + p));
        }
    }
    for (e = 0; e < k->nends; ++e) {
        psimp__kin_end *en = &k->ends[e];
        psimp__kin_push(k, 0.0, (psimp_index)e, PSIMP__KIN_CODE_STEP);
        if (en->neighbour != PSIMP_NONE) en->s_join = psimp__kin_s(k, en->line, k->ends[en->neighbour].start);
    }
    return k->err;
}

/* ---- the arrangement from the final extents --------------------------------------------- */

typedef struct psimp__kin_inc { psimp_index rec, other; } psimp__kin_inc;
typedef struct psimp__kin_sortctx { const psimp__kin *k; psimp_index line; } psimp__kin_sortctx;
typedef struct psimp__kin_out { psimp_index he, vx; } psimp__kin_out;

static int psimp__kin_cmp_inc(const void *a, const void *b, void *ctx)
{
    const psimp__kin_sortctx *c = PSIMP__CAST(const psimp__kin_sortctx *, ctx);
    const psimp__kin_inc *x = PSIMP__CAST(const psimp__kin_inc *, a), *y = PSIMP__CAST(const psimp__kin_inc *, b);
    int o = psimp__kin_order(c->k, c->line, x->other, y->other);
    if (o) return o;
    if (x->other != y->other) return x->other < y->other ? -1 : 1;
    return x->rec < y->rec ? -1 : (x->rec > y->rec);
}
static int psimp__kin_cmp_out(const void *a, const void *b, void *ctx)
{
    const psimp__kin_sortctx *c = PSIMP__CAST(const psimp__kin_sortctx *, ctx);
    const psimp__kin_out *x = PSIMP__CAST(const psimp__kin_out *, a), *y = PSIMP__CAST(const psimp__kin_out *, b);
    /* vx holds line * 2 + (1 when against the line's direction) */
    const psimp__kin_line *lx = &c->k->lines[x->vx >> 1], *ly = &c->k->lines[y->vx >> 1];
    psimp_vec2 u, v;
    u.x = (x->vx & 1u) ? -lx->dx : lx->dx; u.y = (x->vx & 1u) ? -lx->dy : lx->dy;
    v.x = (y->vx & 1u) ? -ly->dx : ly->dx; v.y = (y->vx & 1u) ? -ly->dy : ly->dy;
    return psimp_exact_angle_compare(u, v);
}
static psimp_index psimp__kin_find(psimp_index *parent, psimp_index x)
{
    psimp_index r = x, t;
    while (parent[r] != r) r = parent[r];
    while (parent[x] != r) { t = parent[x]; parent[x] = r; x = t; }
    return r;
}

typedef struct psimp__kin_bw {
    size_t n_inc, n_rec, n_lines, n_lv, n_piece, n_v, n_he;
    psimp_index *inc_off, *parent, *rec_v, *lv_off, *lv, *lv_ref, *ivlo, *ivhi, *inside;
    psimp__kin_inc *inc, *inc_tmp;
    psimp_index *he_origin, *he_code, *out_off, *pos, *next, *face, *vmap, *hmap;
    psimp__kin_out *outs, *outs_tmp;
} psimp__kin_bw;

static void psimp__kin_bw_free(void *ac, psimp__kin_bw *b)
{
    size_t I = sizeof(psimp_index);
    psimp__free(ac, b->inc_off, (b->n_lines + 1) * I);
    psimp__free(ac, b->parent, b->n_rec * I);
    psimp__free(ac, b->rec_v, b->n_rec * I);
    psimp__free(ac, b->lv_off, (b->n_lines + 1) * I);
    psimp__free(ac, b->lv, b->n_inc * I);
    psimp__free(ac, b->lv_ref, b->n_inc * I);
    psimp__free(ac, b->inside, b->n_inc * I);
    psimp__free(ac, b->ivlo, b->n_piece * I);
    psimp__free(ac, b->ivhi, b->n_piece * I);
    psimp__free(ac, b->inc, b->n_inc * sizeof(psimp__kin_inc));
    psimp__free(ac, b->inc_tmp, b->n_inc * sizeof(psimp__kin_inc));
    psimp__free(ac, b->he_origin, b->n_he * I);
    psimp__free(ac, b->he_code, b->n_he * I);
    psimp__free(ac, b->out_off, (b->n_v + 1) * I);
    psimp__free(ac, b->pos, b->n_he * I);
    psimp__free(ac, b->next, b->n_he * I);
    psimp__free(ac, b->face, b->n_he * I);
    psimp__free(ac, b->hmap, b->n_he * I);
    psimp__free(ac, b->vmap, b->n_v * I);
    psimp__free(ac, b->outs, b->n_he * sizeof(psimp__kin_out));
    psimp__free(ac, b->outs_tmp, b->n_he * sizeof(psimp__kin_out));
}

/* Vertices: records sorted along each line, equal positions united. */
static psimp_result psimp__kin_vertices(const psimp__kin *k, psimp__kin_bw *b)
{
    size_t i, j, nl = k->nlines, nr = k->nrecs, nv = 0;
    psimp__kin_sortctx ctx;
    psimp_index *fill;
    b->n_lines = nl; b->n_rec = nr; b->n_inc = 2 * nr;
    b->inc_off = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, nl + 1, sizeof(psimp_index)));
    b->lv_off = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, nl + 1, sizeof(psimp_index)));
    b->parent = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nr, sizeof(psimp_index)));
    b->rec_v = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nr, sizeof(psimp_index)));
    b->inc = PSIMP__CAST(psimp__kin_inc *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp__kin_inc)));
    b->inc_tmp = PSIMP__CAST(psimp__kin_inc *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp__kin_inc)));
    b->lv = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp_index)));
    b->lv_ref = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp_index)));
    b->inside = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * nr, sizeof(psimp_index)));
    if (!b->inc_off || !b->lv_off || !b->parent || !b->rec_v || !b->inc || !b->inc_tmp || !b->lv || !b->lv_ref || !b->inside)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < nr; ++i) { b->inc_off[k->recs[i].a + 1]++; b->inc_off[k->recs[i].b + 1]++; b->parent[i] = (psimp_index)i; }
    for (i = 0; i < nl; ++i) b->inc_off[i + 1] += b->inc_off[i];
    fill = b->lv_off; /* cursor, reset below */
    for (i = 0; i < nl; ++i) fill[i] = b->inc_off[i];
    for (i = 0; i < nr; ++i) {
        psimp__kin_inc *x = &b->inc[fill[k->recs[i].a]++];
        psimp__kin_inc *y = &b->inc[fill[k->recs[i].b]++];
        x->rec = (psimp_index)i; x->other = k->recs[i].b;
        y->rec = (psimp_index)i; y->other = k->recs[i].a;
    }
    ctx.k = k;
    for (i = 0; i < nl; ++i) {
        size_t s = b->inc_off[i], e = b->inc_off[i + 1];
        ctx.line = (psimp_index)i;
        if (e - s > 1)
            psimp__msort_rec(PSIMP__CAST(unsigned char *, (void *)(b->inc + s)), PSIMP__CAST(unsigned char *, (void *)b->inc_tmp), e - s,
                             sizeof(psimp__kin_inc), psimp__kin_cmp_inc, &ctx);
        for (j = s + 1; j < e; ++j)
            if (psimp__kin_order(k, (psimp_index)i, b->inc[j - 1].other, b->inc[j].other) == 0) {
                psimp_index ra = psimp__kin_find(b->parent, b->inc[j - 1].rec), rb = psimp__kin_find(b->parent, b->inc[j].rec);
                if (ra != rb) b->parent[ra > rb ? ra : rb] = ra < rb ? ra : rb;
            }
    }
    for (i = 0; i < nr; ++i) {
        psimp_index r = psimp__kin_find(b->parent, (psimp_index)i);
        b->rec_v[i] = r == i ? (psimp_index)nv++ : b->rec_v[r];
    }
    b->n_v = nv;
    /* distinct vertices along each line */
    b->lv_off[0] = 0;
    for (i = 0, j = 0; i < nl; ++i) {
        size_t s = b->inc_off[i], e = b->inc_off[i + 1], t;
        for (t = s; t < e; ++t) {
            psimp_index v = b->rec_v[b->inc[t].rec];
            if (t > s && b->lv[j - 1] == v) continue;
            b->lv[j] = v; b->lv_ref[j] = b->inc[t].other; j++;
        }
        b->lv_off[i + 1] = (psimp_index)j;
    }
    b->n_lv = j;
    return PSIMP_OK;
}

/* Edges between consecutive vertices of a line inside its covered intervals; half-edge 2e runs
 * along the line, 2e + 1 against it. */
static psimp_result psimp__kin_edges(const psimp__kin *k, psimp__kin_bw *b)
{
    size_t i, t, ne = 0;
    b->n_piece = k->npieces;
    b->ivlo = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, k->npieces, sizeof(psimp_index)));
    b->ivhi = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, k->npieces, sizeof(psimp_index)));
    if (k->npieces && (!b->ivlo || !b->ivhi)) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < k->nlines; ++i) {
        const psimp__kin_line *L = &k->lines[i];
        size_t s = b->lv_off[i], e = b->lv_off[i + 1], ni = 0, j = 0, p;
        psimp_index li = (psimp_index)i;
        for (p = L->piece_first; p < (size_t)L->piece_first + L->piece_count; ++p) {
            psimp_index lo = k->ends[2 * p].stop, hi = k->ends[2 * p + 1].stop;
            if (ni > 0 && psimp__kin_order(k, li, lo, b->ivhi[ni - 1]) <= 0) {
                if (psimp__kin_order(k, li, hi, b->ivhi[ni - 1]) > 0) b->ivhi[ni - 1] = hi;
                continue;
            }
            b->ivlo[ni] = lo; b->ivhi[ni] = hi; ni++;
        }
        for (t = s; t < e; ++t) {
            if (i < 4) { b->inside[t] = 0; continue; }
            while (j < ni && psimp__kin_order(k, li, b->ivhi[j], b->lv_ref[t]) < 0) j++;
            b->inside[t] = (j < ni && psimp__kin_order(k, li, b->ivlo[j], b->lv_ref[t]) <= 0) ? (psimp_index)j : PSIMP_NONE;
        }
        for (t = s; t + 1 < e; ++t)
            if (b->inside[t] != PSIMP_NONE && b->inside[t] == b->inside[t + 1]) ne++;
    }
    b->n_he = 2 * ne;
    if (ne > 0x7FFFFFF0u) return PSIMP_ERR_TOO_LARGE;
    b->he_origin = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * ne, sizeof(psimp_index)));
    b->he_code = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, 2 * ne, sizeof(psimp_index)));
    if (ne && (!b->he_origin || !b->he_code)) return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0, ne = 0; i < k->nlines; ++i)
        for (t = b->lv_off[i]; t + 1 < b->lv_off[i + 1]; ++t)
            if (b->inside[t] != PSIMP_NONE && b->inside[t] == b->inside[t + 1]) {
                b->he_origin[2 * ne] = b->lv[t]; b->he_code[2 * ne] = (psimp_index)(2 * i);
                b->he_origin[2 * ne + 1] = b->lv[t + 1]; b->he_code[2 * ne + 1] = (psimp_index)(2 * i + 1);
                ne++;
            }
    return PSIMP_OK;
}

/* Angular order at every vertex, next pointers, face cycles (face ids in order of their first
 * half-edge; the outer cycle, the one with a box half-edge against its side, is marked NONE). */
static psimp_result psimp__kin_faces(const psimp__kin *k, psimp__kin_bw *b, size_t *nfaces)
{
    size_t i, nh = b->n_he, nv = b->n_v, nf = 0;
    psimp__kin_sortctx ctx;
    b->out_off = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, nv + 1, sizeof(psimp_index)));
    b->vmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nv, sizeof(psimp_index)));
    b->outs = PSIMP__CAST(psimp__kin_out *, psimp__alloc_array(k->ac, nh, sizeof(psimp__kin_out)));
    b->outs_tmp = PSIMP__CAST(psimp__kin_out *, psimp__alloc_array(k->ac, nh, sizeof(psimp__kin_out)));
    b->pos = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nh, sizeof(psimp_index)));
    b->next = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nh, sizeof(psimp_index)));
    b->face = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nh, sizeof(psimp_index)));
    if (!b->out_off || (nv && !b->vmap) || (nh && (!b->outs || !b->outs_tmp || !b->pos || !b->next || !b->face)))
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < nh; ++i) b->out_off[b->he_origin[i] + 1]++;
    for (i = 0; i < nv; ++i) { b->out_off[i + 1] += b->out_off[i]; b->vmap[i] = b->out_off[i]; }
    for (i = 0; i < nh; ++i) {
        psimp__kin_out *o = &b->outs[b->vmap[b->he_origin[i]]++];
        o->he = (psimp_index)i; o->vx = b->he_code[i];
    }
    ctx.k = k; ctx.line = 0;
    for (i = 0; i < nv; ++i) {
        size_t s = b->out_off[i], e = b->out_off[i + 1], t;
        if (e - s > 1)
            psimp__msort_rec(PSIMP__CAST(unsigned char *, (void *)(b->outs + s)), PSIMP__CAST(unsigned char *, (void *)b->outs_tmp), e - s,
                             sizeof(psimp__kin_out), psimp__kin_cmp_out, &ctx);
        for (t = s; t < e; ++t) b->pos[b->outs[t].he] = (psimp_index)(t - s);
    }
    for (i = 0; i < nh; ++i) {
        psimp_index tw = (psimp_index)(i ^ 1u), v = b->he_origin[tw];
        size_t s = b->out_off[v], deg = b->out_off[v + 1] - s;
        b->next[i] = b->outs[s + (b->pos[tw] + deg - 1) % deg].he;
        b->face[i] = PSIMP_NONE;
    }
    for (i = 0; i < nh; ++i) {
        psimp_index h = (psimp_index)i;
        size_t steps = 0;
        int outer = 0;
        if (b->face[i] != PSIMP_NONE) continue;
        do {
            if ((b->he_code[h] >> 1) < 4 && (b->he_code[h] & 1u)) outer = 1;
            b->face[h] = (psimp_index)nf;
            h = b->next[h];
            if (++steps > nh) return PSIMP_ERR_INTERNAL;
        } while (h != (psimp_index)i);
        if (outer) { /* the outer cycle: marked PSIMP_NONE - 1, dropped from the output */
            h = (psimp_index)i;
            do { b->face[h] = PSIMP_NONE - 1u; h = b->next[h]; } while (h != (psimp_index)i);
        } else {
            nf++;
        }
    }
    *nfaces = nf;
    return PSIMP_OK;
}

/* a b - c d rounded from its exact expansion: the meet of two nearly parallel lines keeps full
 * precision (the plain formula loses eps / sin(angle), 1e-13 of R at 1e-3 rad). */
static double psimp__kin_cross_acc(double a, double b, double c, double d)
{
    double h[4], s = 0.0;
    int n = psimp__exact_cross2(a, b, c, d, h), i;
    for (i = 0; i < n; ++i) s += h[i];
    return s;
}
typedef struct psimp__kin_vkey { psimp_index l0, l1, v; } psimp__kin_vkey;
static int psimp__kin_cmp_vkey(const void *a, const void *b, void *ctx)
{
    const psimp__kin_vkey *x = PSIMP__CAST(const psimp__kin_vkey *, a), *y = PSIMP__CAST(const psimp__kin_vkey *, b);
    (void)ctx;
    if (x->l0 != y->l0) return x->l0 < y->l0 ? -1 : 1;
    return x->l1 < y->l1 ? -1 : (x->l1 > y->l1);
}
/* Canonical vertex numbering: by the two lowest lines through the vertex, so the output does not
 * depend on the order in which the simulation met the vertices (grid or all pairs alike). The
 * defining pair is the most transverse pair of all the lines through the vertex. */
static psimp_result psimp__kin_output_vertices(const psimp__kin *k, psimp__kin_bw *b, size_t nf, psimp_partition *out)
{
    size_t i, j, t, nh = b->n_he, nv = b->n_v, kv = 0;
    psimp_index *vl_off, *vl;
    psimp__kin_vkey *keys;
    psimp_result r = PSIMP_OK;
    vl_off = PSIMP__CAST(psimp_index *, psimp__calloc_array(k->ac, nv + 1, sizeof(psimp_index)));
    vl = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, b->n_lv, sizeof(psimp_index)));
    keys = PSIMP__CAST(psimp__kin_vkey *, psimp__alloc_array(k->ac, nv, sizeof(psimp__kin_vkey)));
    if (!vl_off || (b->n_lv && !vl) || (nv && !keys)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < b->n_lv; ++i) vl_off[b->lv[i] + 1]++;
    for (i = 0; i < nv; ++i) { vl_off[i + 1] += vl_off[i]; b->vmap[i] = vl_off[i]; }
    for (i = 0; i < k->nlines; ++i) /* lines in increasing order: each vertex list comes out sorted */
        for (t = b->lv_off[i]; t < b->lv_off[i + 1]; ++t) vl[b->vmap[b->lv[t]]++] = (psimp_index)i;
    for (i = 0; i < nv; ++i) b->vmap[i] = PSIMP_NONE;
    for (i = 0; i < nh; ++i)
        if (b->face[i] < nf) b->vmap[b->he_origin[i]] = 0;
    for (i = 0; i < nv; ++i)
        if (b->vmap[i] != PSIMP_NONE) {
            keys[kv].l0 = vl[vl_off[i]];
            keys[kv].l1 = vl_off[i + 1] - vl_off[i] > 1 ? vl[vl_off[i] + 1] : PSIMP_NONE;
            keys[kv].v = (psimp_index)i;
            kv++;
        }
    if ((r = psimp__sort(k->ac, keys, kv, sizeof(psimp__kin_vkey), psimp__kin_cmp_vkey, NULL)) != PSIMP_OK) goto done;
    out->vertices = PSIMP__CAST(psimp_partition_vertex *, psimp__calloc_array(k->ac, kv, sizeof(psimp_partition_vertex)));
    if (kv && !out->vertices) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    out->vertex_count = kv;
    for (j = 0; j < kv; ++j) {
        psimp_index v = keys[j].v, a0 = PSIMP_NONE, a1 = PSIMP_NONE;
        psimp_partition_vertex *pv = &out->vertices[j];
        const psimp__kin_line *la, *lb;
        double best = -1.0, tt;
        size_t p, q;
        b->vmap[v] = (psimp_index)j;
        for (p = vl_off[v]; p < vl_off[v + 1]; ++p)
            for (q = p + 1; q < vl_off[v + 1]; ++q) {
                const psimp__kin_line *x = &k->lines[vl[p]], *y = &k->lines[vl[q]];
                double sn = fabs(x->ux * y->uy - x->uy * y->ux);
                if (sn > best) { best = sn; a0 = vl[p]; a1 = vl[q]; }
            }
        if (a0 == PSIMP_NONE) { r = PSIMP_ERR_INTERNAL; goto done; }
        pv->line0 = a0; pv->line1 = a1;
        la = &k->lines[a0]; lb = &k->lines[a1];
        tt = psimp__kin_cross_acc(lb->px - la->px, lb->dy, lb->py - la->py, lb->dx) /
             psimp__kin_cross_acc(la->dx, lb->dy, la->dy, lb->dx);
        pv->x = k->ox + k->osc * (la->px + tt * la->dx);
        pv->y = k->oy + k->osc * (la->py + tt * la->dy);
    }
done:
    psimp__free(k->ac, vl_off, (nv + 1) * sizeof(psimp_index));
    psimp__free(k->ac, vl, b->n_lv * sizeof(psimp_index));
    psimp__free(k->ac, keys, nv * sizeof(psimp__kin_vkey));
    return r;
}

/* Half-edges and faces of the partition, face-major, each face from its lowest half-edge. */
static psimp_result psimp__kin_output_cells(const psimp__kin *k, psimp__kin_bw *b, size_t nf, psimp_partition *out)
{
    size_t i, nh = b->n_he, kh = 0, f;
    psimp_index *start;
    psimp_result r;
    b->hmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nh, sizeof(psimp_index)));
    if (nh && !b->hmap) return PSIMP_ERR_OUT_OF_MEMORY;
    if ((r = psimp__kin_output_vertices(k, b, nf, out)) != PSIMP_OK) return r;
    for (i = 0; i < nh; ++i) kh += b->face[i] < nf;
    out->halfedges = PSIMP__CAST(psimp_partition_halfedge *, psimp__calloc_array(k->ac, kh, sizeof(psimp_partition_halfedge)));
    out->faces = PSIMP__CAST(psimp_partition_face *, psimp__calloc_array(k->ac, nf, sizeof(psimp_partition_face)));
    start = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nf, sizeof(psimp_index)));
    if ((kh && !out->halfedges) || (nf && (!out->faces || !start))) {
        psimp__free(k->ac, start, nf * sizeof(psimp_index));
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    out->halfedge_count = kh; out->face_count = nf;
    for (f = 0; f < nf; ++f) start[f] = PSIMP_NONE;
    for (i = 0; i < nh; ++i)
        if (b->face[i] < nf && start[b->face[i]] == PSIMP_NONE) start[b->face[i]] = (psimp_index)i;
    for (f = 0, kh = 0; f < nf; ++f) {
        psimp_index h = start[f];
        out->faces[f].first = (psimp_index)kh;
        do { b->hmap[h] = (psimp_index)kh++; h = b->next[h]; } while (h != start[f]);
        out->faces[f].count = (psimp_index)kh - out->faces[f].first;
    }
    for (i = 0; i < nh; ++i) {
        psimp_partition_halfedge *he;
        if (b->face[i] >= nf) continue;
        he = &out->halfedges[b->hmap[i]];
        he->origin = b->vmap[b->he_origin[i]];
        he->line = b->he_code[i] >> 1;
        he->face = b->face[i];
        he->twin = b->face[i ^ 1u] < nf ? b->hmap[i ^ 1u] : PSIMP_NONE;
    }
    psimp__free(k->ac, start, nf * sizeof(psimp_index));
    return PSIMP_OK;
}

/* Lines, segments and line_segments of the partition. */
static psimp_result psimp__kin_output_lines(const psimp__kin *k, const psimp__kin_work *w, const psimp_segment2 *segs,
                                            size_t n, psimp_partition *out)
{
    size_t i, j, nls = 0;
    const psimp_frame *fr = &out->frame;
    for (i = 4; i < k->nlines; ++i) nls += w->member_first[i + 1] - w->member_first[i];
    out->lines = PSIMP__CAST(psimp_partition_line *, psimp__calloc_array(k->ac, k->nlines, sizeof(psimp_partition_line)));
    out->segments = PSIMP__CAST(psimp_segment2 *, psimp__alloc_array(k->ac, n, sizeof(psimp_segment2)));
    out->line_segments = PSIMP__CAST(psimp_index *, psimp__alloc_array(k->ac, nls, sizeof(psimp_index)));
    if (!out->lines || (n && !out->segments) || (nls && !out->line_segments)) return PSIMP_ERR_OUT_OF_MEMORY;
    out->line_count = k->nlines; out->segment_count = n; out->line_segment_count = nls;
    if (n) memcpy(out->segments, segs, n * sizeof(psimp_segment2));
    for (i = 0, nls = 0; i < k->nlines; ++i) {
        const psimp__kin_line *L = &k->lines[i];
        psimp_partition_line *pl = &out->lines[i];
        pl->line.a = -L->uy; pl->line.b = L->ux;
        pl->line.c = -(pl->line.a * (k->ox + k->osc * L->px) + pl->line.b * (k->oy + k->osc * L->py));
        pl->is_boundary = i < 4;
        pl->segment_first = (psimp_index)nls;
        if (i < 4) continue;
        for (j = w->member_first[i]; j < w->member_first[i + 1]; ++j) {
            const psimp_segment2 *s = &segs[w->members[j]];
            double x0 = (s->x0 - fr->cx) / fr->scale, y0 = (s->y0 - fr->cy) / fr->scale;
            double x1 = (s->x1 - fr->cx) / fr->scale, y1 = (s->y1 - fr->cy) / fr->scale;
            pl->fidelity[0] += 0.5 * (x0 * x0 + x1 * x1);
            pl->fidelity[1] += 0.5 * (x0 * y0 + x1 * y1);
            pl->fidelity[2] += 0.5 * (x0 + x1);
            pl->fidelity[3] += 0.5 * (y0 * y0 + y1 * y1);
            pl->fidelity[4] += 0.5 * (y0 + y1);
            pl->fidelity[5] += 1.0;
            out->line_segments[nls++] = w->members[j];
        }
        pl->segment_count = (psimp_index)nls - pl->segment_first;
    }
    return PSIMP_OK;
}

/* ---- contraction of float-degenerate clusters -------------------------------------------- */

/* Vertices that are exactly distinct but closer than a threshold T (nearly concurrent lines)
 * cannot be represented faithfully in doubles: their faces would have zero or negative float
 * area. Such clusters are contracted to one vertex (at the intersection of its most transverse
 * pair of lines), the edges and faces inside them dropped. A cluster whose contraction would
 * create a 2-gon, a repeated edge or two lines sharing two vertices is frozen (left as is) and the
 * others are retried; then T shrinks by 16 (2^-36 down to 2^-52 of R), so a frozen cluster is
 * still contracted at the finer scale where only its float-degenerate core goes. */
#define PSIMP__KIN_CLUSTER (1.0 / 68719476736.0)        /* 2^-36: the coarsest threshold */
#define PSIMP__KIN_CLUSTER_MIN (1.0 / 4503599627370496.0) /* 2^-52: the finest */
#define PSIMP__KIN_SLIVER (1.0 / 1099511627776.0)         /* 2^-40: smallest reach of a sliver */

static psimp_index psimp__kin_hnext(const psimp_partition *p, psimp_index h)
{
    const psimp_partition_face *f = &p->faces[p->halfedges[h].face];
    return h + 1 < f->first + f->count ? h + 1 : f->first;
}
static int psimp__kin_cmp_u64(const void *a, const void *b, void *ctx)
{
    uint64_t x = *PSIMP__CAST(const uint64_t *, a), y = *PSIMP__CAST(const uint64_t *, b);
    (void)ctx;
    return (x > y) - (x < y);
}
/* A pair of lines (la << 32 | lb) at a contracted vertex v. */
typedef struct psimp__kin_pv { uint64_t key; psimp_index v, pad; } psimp__kin_pv;
static int psimp__kin_cmp_pv(const void *a, const void *b, void *ctx)
{
    const psimp__kin_pv *x = PSIMP__CAST(const psimp__kin_pv *, a), *y = PSIMP__CAST(const psimp__kin_pv *, b);
    (void)ctx;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return (x->v > y->v) - (x->v < y->v);
}
/* Scratch of the contraction; fz per vertex: bit 1 frozen, bits 2, 8 and 16 root of an offending
 * cluster (16: the narrower end of a repeated edge), bit 4 to be frozen. */
typedef struct psimp__kin_ctr {
    psimp_index *cl, *hnew, *fcount, *vnew;
    uint64_t *keys;
    psimp__kin_pv *pairs;
    unsigned char *fz, *lm;     /* lm per line: 1 when it meets another line twice */
    double *ext;                /* per cluster root: extent, -1 for a singleton */
    double T;
    size_t nkeys, npairs, cpairs;
} psimp__kin_ctr;

static int psimp__kin_ctr_unite(psimp__kin_ctr *c, psimp_index a, psimp_index b)
{
    psimp_index x, y;
    if ((c->fz[a] | c->fz[b]) & 1u) return 0;
    x = psimp__kin_find(c->cl, a); y = psimp__kin_find(c->cl, b);
    if (x == y) return 0;
    c->cl[x > y ? x : y] = x < y ? x : y;
    return 1;
}
/* Unites all the vertices of face f when its bounding box is below `times` thresholds; returns
 * 1 when something was united. */
static int psimp__kin_ctr_face(const psimp_partition *p, psimp__kin_ctr *c, psimp_index fi, double times)
{
    const psimp_partition_face *f = &p->faces[fi];
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    psimp_index h;
    int any = 0;
    for (h = f->first; h < f->first + f->count; ++h) {
        const psimp_partition_vertex *v = &p->vertices[p->halfedges[h].origin];
        x0 = v->x < x0 ? v->x : x0; x1 = v->x > x1 ? v->x : x1;
        y0 = v->y < y0 ? v->y : y0; y1 = v->y > y1 ? v->y : y1;
    }
    if (!(x1 - x0 < times * c->T && y1 - y0 < times * c->T)) return 0;
    for (h = f->first + 1; h < f->first + f->count; ++h)
        any |= psimp__kin_ctr_unite(c, p->halfedges[f->first].origin, p->halfedges[h].origin);
    return any;
}
/* Flattens the clusters, marks the internal half-edges (PSIMP_NONE in hnew) and counts what stays
 * of every face. */
static void psimp__kin_ctr_count(const psimp_partition *p, psimp__kin_ctr *c)
{
    size_t i;
    for (i = 0; i < p->vertex_count; ++i) { c->cl[i] = psimp__kin_find(c->cl, (psimp_index)i); c->ext[i] = -1.0; }
    for (i = 0; i < p->vertex_count; ++i) { /* extent of every non-trivial cluster (-1: singleton) */
        const psimp_partition_vertex *a = &p->vertices[i], *b = &p->vertices[c->cl[i]];
        double d = fabs(a->x - b->x) > fabs(a->y - b->y) ? fabs(a->x - b->x) : fabs(a->y - b->y);
        if (c->cl[i] != i && d > c->ext[c->cl[i]]) c->ext[c->cl[i]] = d;
    }
    for (i = 0; i < p->face_count; ++i) c->fcount[i] = 0;
    for (i = 0; i < p->halfedge_count; ++i) {
        psimp_index u = c->cl[p->halfedges[i].origin], v = c->cl[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin];
        c->hnew[i] = u == v ? PSIMP_NONE : 0;
        if (u != v) c->fcount[p->halfedges[i].face]++;
    }
}
/* Clusters by union-find (root = lowest vertex) over edges shorter than T, skipping frozen
 * vertices. Returns 1 when some cluster has two or more vertices. */
static int psimp__kin_ctr_clusters(const psimp_partition *p, psimp__kin_ctr *c)
{
    size_t i;
    int any = 0, round;
    double sliver;
    for (i = 0; i < p->vertex_count; ++i) c->cl[i] = (psimp_index)i;
    for (i = 0; i < p->halfedge_count; ++i) {
        psimp_index o = p->halfedges[i].origin, d = p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin;
        const psimp_partition_vertex *a = &p->vertices[o], *b = &p->vertices[d];
        if (fabs(a->x - b->x) < c->T && fabs(a->y - b->y) < c->T) any |= psimp__kin_ctr_unite(c, o, d);
    }
    if (!any) return 0;
    for (i = 0; i < p->face_count; ++i) (void)psimp__kin_ctr_face(p, c, (psimp_index)i, 4.0);
    /* faces left with 1 or 2 edges (slivers) go whole too, up to 64 T but at least 2^-40 (a
     * sliver may be far longer than the sub-ulp edge that seeds it) */
    sliver = 64.0 * c->T > PSIMP__KIN_SLIVER ? 64.0 : PSIMP__KIN_SLIVER / c->T;
    for (round = 0; round < 4; ++round) {
        int more = 0;
        psimp__kin_ctr_count(p, c);
        for (i = 0; i < p->face_count; ++i)
            if (c->fcount[i] == 1 || c->fcount[i] == 2) more |= psimp__kin_ctr_face(p, c, (psimp_index)i, sliver);
        if (!more) break;
    }
    psimp__kin_ctr_count(p, c);
    return 1;
}
/* Of two offending clusters a, b, marks the wider one (both when as wide) with `bit`, the other
 * with `other`: only the wider one loses its vertices on the offending lines or edges. */
static void psimp__kin_ctr_bad(psimp__kin_ctr *c, psimp_index a, psimp_index b, unsigned bit, unsigned other)
{
    double ea = c->ext[c->cl[a]], eb = c->ext[c->cl[b]];
    c->fz[c->cl[a]] |= (unsigned char)(ea >= eb ? bit : other);
    c->fz[c->cl[b]] |= (unsigned char)(eb >= ea ? bit : other);
}
/* Marks the clusters whose contraction would leave a 2-gon or a repeated edge. */
static psimp_result psimp__kin_ctr_check_edges(void *ac, const psimp_partition *p, psimp__kin_ctr *c)
{
    size_t i, n = 0;
    psimp_result r;
    for (i = 0; i < p->face_count; ++i)
        if (c->fcount[i] == 1 || c->fcount[i] == 2) { /* keep its longest collapsed edge */
            psimp_index h, best = PSIMP_NONE;
            double bl = -1.0;
            for (h = p->faces[i].first; h < p->faces[i].first + p->faces[i].count; ++h) {
                const psimp_partition_vertex *u = &p->vertices[p->halfedges[h].origin];
                const psimp_partition_vertex *v = &p->vertices[p->halfedges[psimp__kin_hnext(p, h)].origin];
                double l = fabs(u->x - v->x) + fabs(u->y - v->y);
                if (c->hnew[h] == PSIMP_NONE && l > bl) { bl = l; best = h; }
            }
            c->fz[p->halfedges[best].origin] |= 4u;
            c->fz[p->halfedges[psimp__kin_hnext(p, best)].origin] |= 4u;
        }
    for (i = 0; i < p->halfedge_count; ++i)
        if (c->hnew[i] != PSIMP_NONE)
            c->keys[n++] = ((uint64_t)c->cl[p->halfedges[i].origin] << 32) |
                           c->cl[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin];
    if ((r = psimp__sort(ac, c->keys, n, sizeof(uint64_t), psimp__kin_cmp_u64, NULL)) != PSIMP_OK) return r;
    for (i = 1; i < n; ++i)
        if (c->keys[i] == c->keys[i - 1]) {
            psimp__kin_ctr_bad(c, (psimp_index)(c->keys[i] >> 32), (psimp_index)(c->keys[i] & 0xFFFFFFFFu), 2u, 16u);
        }
    return PSIMP_OK;
}
/* Marks the clusters where two lines would meet a second time; leaves the sorted unique (vertex,
 * line) incidences in keys[0, nkeys). */
static psimp_result psimp__kin_ctr_check_pairs(void *ac, const psimp_partition *p, psimp__kin_ctr *c)
{
    size_t i, j, n = 0, s;
    psimp_result r;
    for (i = 0; i < p->halfedge_count; ++i)
        if (c->hnew[i] != PSIMP_NONE) {
            c->keys[n++] = ((uint64_t)c->cl[p->halfedges[i].origin] << 32) | p->halfedges[i].line;
            c->keys[n++] = ((uint64_t)c->cl[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin] << 32) |
                           p->halfedges[i].line;
        }
    if ((r = psimp__sort(ac, c->keys, n, sizeof(uint64_t), psimp__kin_cmp_u64, NULL)) != PSIMP_OK) return r;
    for (i = 0, j = 0; i < n; ++i) /* unique (vertex, line) */
        if (j == 0 || c->keys[i] != c->keys[j - 1]) c->keys[j++] = c->keys[i];
    c->nkeys = n = j;
    c->npairs = 0;
    for (s = 0; s < n; s = j) {
        size_t a, b;
        for (j = s; j < n && (c->keys[j] >> 32) == (c->keys[s] >> 32); ++j) {}
        for (a = s; a < j; ++a)
            for (b = a + 1; b < j; ++b) {
                uint32_t la = (uint32_t)c->keys[a], lb = (uint32_t)c->keys[b];
                if (PSIMP__GROW(ac, c->pairs, c->cpairs, c->npairs + 1) != PSIMP_OK) return PSIMP_ERR_OUT_OF_MEMORY;
                c->pairs[c->npairs].key = la < lb ? ((uint64_t)la << 32) | lb : ((uint64_t)lb << 32) | la;
                c->pairs[c->npairs].v = (psimp_index)(c->keys[s] >> 32); c->pairs[c->npairs].pad = 0;
                c->npairs++;
            }
    }
    if ((r = psimp__sort(ac, c->pairs, c->npairs, sizeof(psimp__kin_pv), psimp__kin_cmp_pv, NULL)) != PSIMP_OK) return r;
    for (i = 1; i < c->npairs; ++i)
        if (c->pairs[i].key == c->pairs[i - 1].key) {
            psimp__kin_ctr_bad(c, c->pairs[i].v, c->pairs[i - 1].v, 8u, 0u);
            c->lm[c->pairs[i].key >> 32] = 1; c->lm[(uint32_t)c->pairs[i].key] = 1;
        }
    return PSIMP_OK;
}
/* Freezes the vertices behind the offences (not whole clusters: a chain of tiny faces can unite
 * a whole star, and most of it may still go); *ok = 1 when there was none. Every offence involves
 * a non-trivial cluster, whose vertices are not frozen yet, so every round freezes something. */
static psimp_result psimp__kin_ctr_valid(void *ac, const psimp_partition *p, psimp__kin_ctr *c, int *ok)
{
    size_t i;
    psimp_result r;
    *ok = 0;
    if ((r = psimp__kin_ctr_check_edges(ac, p, c)) != PSIMP_OK) return r;
    if ((r = psimp__kin_ctr_check_pairs(ac, p, c)) != PSIMP_OK) return r;
    for (i = 0; i < p->halfedge_count; ++i) { /* the edges between offending clusters */
        psimp_index o = p->halfedges[i].origin, d = p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin;
        unsigned fo = c->fz[c->cl[o]], fd = c->fz[c->cl[d]];
        if (c->hnew[i] == PSIMP_NONE) continue;
        if ((fo & 2u) && (fd & 18u)) c->fz[o] |= 4u;
        if ((fd & 2u) && (fo & 18u)) c->fz[d] |= 4u;
        if (c->lm[p->halfedges[i].line]) {
            if (fo & 8u) c->fz[o] |= 4u;
            if (fd & 8u) c->fz[d] |= 4u;
        }
    }
    *ok = 1;
    for (i = 0; i < p->vertex_count; ++i)
        if (c->fz[i] & 4u) { c->fz[i] = 1u; *ok = 0; }
    for (i = 0; i < p->vertex_count; ++i) c->fz[i] &= 1u;
    for (i = 0; i < p->line_count; ++i) c->lm[i] = 0;
    return PSIMP_OK;
}
/* Rewrites the partition in place with the clusters contracted (arrays only shrink). The keys
 * still hold the sorted (vertex, line) incidences. */
static void psimp__kin_ctr_apply(psimp_partition *p, psimp__kin_ctr *c, size_t nkeys)
{
    size_t i, nv = 0, nh = 0, nf = 0, f, s, j;
    for (i = 0; i < p->vertex_count; ++i) c->vnew[i] = PSIMP_NONE;
    for (i = 0; i < p->halfedge_count; ++i)
        if (c->hnew[i] != PSIMP_NONE) c->vnew[c->cl[p->halfedges[i].origin]] = 0;
    for (i = 0; i < p->vertex_count; ++i)
        if (c->vnew[i] != PSIMP_NONE) c->vnew[i] = (psimp_index)nv++;
    /* a contracted vertex sits at the meet of its most transverse pair of lines */
    for (s = 0; s < nkeys; s = j) {
        psimp_index v = (psimp_index)(c->keys[s] >> 32), l0 = PSIMP_NONE, l1 = PSIMP_NONE;
        double best = -1.0;
        size_t a, b;
        for (j = s; j < nkeys && (c->keys[j] >> 32) == v; ++j) {}
        for (a = s; a < j; ++a)
            for (b = a + 1; b < j; ++b) {
                psimp_line2 x = p->lines[(uint32_t)c->keys[a]].line, y = p->lines[(uint32_t)c->keys[b]].line;
                double sn = fabs(x.a * y.b - x.b * y.a);
                if (sn > best) { best = sn; l0 = (uint32_t)c->keys[a]; l1 = (uint32_t)c->keys[b]; }
            }
        if (l0 != PSIMP_NONE && !(p->vertices[v].line0 == l0 && p->vertices[v].line1 == l1)) {
            psimp_vec2 e;
            if (psimp_point2_euclid(psimp_line2_meet(p->lines[l0].line, p->lines[l1].line), &e)) {
                p->vertices[v].x = e.x; p->vertices[v].y = e.y;
                p->vertices[v].line0 = l0; p->vertices[v].line1 = l1;
            }
        }
    }
    for (i = 0; i < p->vertex_count; ++i)
        if (c->vnew[i] != PSIMP_NONE) p->vertices[c->vnew[i]] = p->vertices[i];
    for (f = 0; f < p->face_count; ++f) { /* new ids, in face order */
        const psimp_partition_face *fc = &p->faces[f];
        if (c->fcount[f] == 0) continue;
        for (i = fc->first; i < (size_t)fc->first + fc->count; ++i)
            if (c->hnew[i] != PSIMP_NONE) c->hnew[i] = (psimp_index)nh++;
    }
    for (i = 0, nh = 0; i < p->halfedge_count; ++i) {
        psimp_partition_halfedge h = p->halfedges[i];
        if (c->hnew[i] == PSIMP_NONE) continue;
        h.origin = c->vnew[c->cl[h.origin]];
        h.twin = h.twin == PSIMP_NONE ? PSIMP_NONE : c->hnew[h.twin];
        p->halfedges[nh++] = h;
    }
    for (f = 0; f < p->face_count; ++f) {
        psimp_index first = PSIMP_NONE;
        if (c->fcount[f] == 0) continue;
        for (i = p->faces[f].first; i < (size_t)p->faces[f].first + p->faces[f].count && first == PSIMP_NONE; ++i)
            if (c->hnew[i] != PSIMP_NONE) first = c->hnew[i];
        p->faces[nf].first = first; p->faces[nf].count = c->fcount[f];
        for (i = first; i < (size_t)first + c->fcount[f]; ++i) p->halfedges[i].face = (psimp_index)nf;
        nf++;
    }
    p->vertex_count = nv; p->halfedge_count = nh; p->face_count = nf;
}
/* Shrinks one output array from `old` to `now` elements; on failure keeps the old count. */
static psimp_result psimp__kin_shrink(void *ac, void **arr, size_t *count, size_t old, size_t now, size_t elem)
{
    void *q;
    if (now == old) return PSIMP_OK;
    if (now == 0) { psimp__free(ac, *arr, old * elem); *arr = NULL; *count = 0; return PSIMP_OK; }
    q = psimp__realloc(ac, *arr, old * elem, now * elem);
    if (!q) { *count = old; return PSIMP_ERR_OUT_OF_MEMORY; }
    *arr = q; *count = now;
    return PSIMP_OK;
}
/* Applies the contraction and shrinks the arrays to the new counts. */
static psimp_result psimp__kin_ctr_commit(void *ac, psimp_partition *p, psimp__kin_ctr *c)
{
    size_t nv = p->vertex_count, nh = p->halfedge_count, nf = p->face_count, vn, hn, fn;
    void *v, *h, *f;
    psimp_result r;
    psimp__kin_ctr_apply(p, c, c->nkeys);
    vn = p->vertex_count; hn = p->halfedge_count; fn = p->face_count;
    v = p->vertices; h = p->halfedges; f = p->faces;
    p->vertex_count = nv; p->halfedge_count = nh; p->face_count = nf;
    r = psimp__kin_shrink(ac, &v, &p->vertex_count, nv, vn, sizeof(psimp_partition_vertex));
    p->vertices = PSIMP__CAST(psimp_partition_vertex *, v);
    if (r == PSIMP_OK) r = psimp__kin_shrink(ac, &h, &p->halfedge_count, nh, hn, sizeof(psimp_partition_halfedge));
    p->halfedges = PSIMP__CAST(psimp_partition_halfedge *, h);
    if (r == PSIMP_OK) r = psimp__kin_shrink(ac, &f, &p->face_count, nf, fn, sizeof(psimp_partition_face));
    p->faces = PSIMP__CAST(psimp_partition_face *, f);
    return r;
}
/* One level of the contraction, threshold T: freeze offending clusters until the rest is valid. */
static psimp_result psimp__kin_contract_level(void *ac, psimp_partition *p, double T)
{
    psimp__kin_ctr c;
    psimp_result r = PSIMP_OK;
    size_t nv = p->vertex_count, nh = p->halfedge_count, nf = p->face_count, keys = 2 * nh, i;
    int ok = 0, round;
    memset(&c, 0, sizeof(c));
    c.T = T;
    for (i = 0; i < nh; ++i) { /* most partitions have no short edge at all */
        const psimp_partition_vertex *a = &p->vertices[p->halfedges[i].origin];
        const psimp_partition_vertex *b = &p->vertices[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin];
        if (fabs(a->x - b->x) < T && fabs(a->y - b->y) < T) break;
    }
    if (i == nh) return PSIMP_OK;
    c.cl = PSIMP__CAST(psimp_index *, psimp__alloc_array(ac, nv, sizeof(psimp_index)));
    c.vnew = PSIMP__CAST(psimp_index *, psimp__alloc_array(ac, nv, sizeof(psimp_index)));
    c.hnew = PSIMP__CAST(psimp_index *, psimp__alloc_array(ac, nh, sizeof(psimp_index)));
    c.fcount = PSIMP__CAST(psimp_index *, psimp__alloc_array(ac, nf, sizeof(psimp_index)));
    c.keys = PSIMP__CAST(uint64_t *, psimp__alloc_array(ac, keys, sizeof(uint64_t)));
    c.fz = PSIMP__CAST(unsigned char *, psimp__calloc_array(ac, nv, 1));
    c.lm = PSIMP__CAST(unsigned char *, psimp__calloc_array(ac, p->line_count, 1));
    c.ext = PSIMP__CAST(double *, psimp__alloc_array(ac, nv, sizeof(double)));
    if (!c.cl || !c.vnew || !c.hnew || !c.fcount || !c.keys || !c.fz || !c.lm || !c.ext) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    /* every round freezes at least one vertex of a non-trivial cluster, so this terminates */
    for (round = 0; round < 1000 && !ok; ++round) {
        if (!psimp__kin_ctr_clusters(p, &c)) break;
        if ((r = psimp__kin_ctr_valid(ac, p, &c, &ok)) != PSIMP_OK) goto done;
    }
    if (ok) r = psimp__kin_ctr_commit(ac, p, &c);
done:
    psimp__free(ac, c.cl, nv * sizeof(psimp_index));
    psimp__free(ac, c.vnew, nv * sizeof(psimp_index));
    psimp__free(ac, c.hnew, nh * sizeof(psimp_index));
    psimp__free(ac, c.fcount, nf * sizeof(psimp_index));
    psimp__free(ac, c.keys, keys * sizeof(uint64_t));
    psimp__free(ac, c.fz, nv);
    psimp__free(ac, c.lm, p->line_count);
    psimp__free(ac, c.ext, nv * sizeof(double));
    psimp__free(ac, c.pairs, c.cpairs * sizeof(psimp__kin_pv));
    return r;
}
/* Last resort for an edge shorter than an ulp that no contraction could remove (its ends sit on
 * lines that meet again nearby): its end moves a few ulps along the edge's line, away from its
 * origin, on the side that keeps the face (the rest of which is far away in comparison) on the
 * left. Off its other line by a few ulps, far below any tolerance. */
static void psimp__kin_nudge(psimp_partition *p)
{
    size_t i;
    for (i = 0; i < p->halfedge_count; ++i) {
        const psimp_partition_halfedge *he = &p->halfedges[i];
        const psimp_partition_face *f = &p->faces[he->face];
        psimp_partition_vertex *o = &p->vertices[he->origin];
        psimp_partition_vertex *d = &p->vertices[p->halfedges[psimp__kin_hnext(p, (psimp_index)i)].origin];
        double ux = p->lines[he->line].line.b, uy = -p->lines[he->line].line.a, cx = 0.0, cy = 0.0, del;
        psimp_index h;
        if (o == d || o->x != d->x || o->y != d->y) continue;
        for (h = f->first; h < f->first + f->count; ++h) {
            cx += p->vertices[p->halfedges[h].origin].x - o->x;
            cy += p->vertices[p->halfedges[h].origin].y - o->y;
        }
        if (ux * cy - uy * cx < 0.0) { ux = -ux; uy = -uy; }
        del = 8.0 * 2.220446049250313e-16 * (fabs(o->x) + fabs(o->y) + 1e-300);
        d->x = o->x + ux * del; d->y = o->y + uy * del;
    }
}
static psimp_result psimp__kin_contract(void *ac, psimp_partition *p)
{
    double T;
    psimp_result r = PSIMP_OK;
    for (T = PSIMP__KIN_CLUSTER; T >= PSIMP__KIN_CLUSTER_MIN && r == PSIMP_OK; T *= 1.0 / 16.0)
        r = psimp__kin_contract_level(ac, p, T);
    if (r == PSIMP_OK) psimp__kin_nudge(p);
    return r;
}

PSIMP_API psimp_kinetic_options psimp_kinetic_options_default(void)
{
    psimp_kinetic_options o;
    memset(&o, 0, sizeof(o));
    return o;
}

/* "segment N has a NaN or infinite coordinate" without stdio. */
static void psimp__kin_diag_nonfinite(psimp_diag *diag, size_t index)
{
    char msg[64], num[24];
    const char *head = "segment ", *tail = " has a NaN or infinite coordinate";
    size_t n = 0, d = 0, v = index;
    do { num[d++] = (char)('0' + (int)(v % 10)); v /= 10; } while (v && d < sizeof(num));
    memcpy(msg, head, 8); n = 8;
    while (d) msg[n++] = num[--d];
    memcpy(msg + n, tail, strlen(tail) + 1);
    psimp__diag_set(diag, index + 1, index, msg);
}

/* sqrt(a^2 + b^2) without underflow or overflow in the squares. */
static double psimp__kin_hypot(double a, double b)
{
    double x = fabs(a), y = fabs(b), t;
    if (x < y) { t = x; x = y; y = t; }
    if (x == 0.0) return 0.0;
    t = y / x;
    return x * sqrt(1.0 + t * t);
}
/* Frame and snapped box: bbox + margin, centre, half diagonal. Snapping happens in a frame with
 * a power-of-two scale and a round centre, so that world coordinates on a dyadic grid (integers,
 * halves, ...) stay exact and world-exact collinearity and concurrency survive the snapping. */
static void psimp__kin_frame(const psimp_segment2 *s, size_t n, double margin, psimp_partition *out, psimp__kin *k)
{
    double x0 = 0.0, y0 = 0.0, x1 = 0.0, y1 = 0.0, diag, m, cx, cy, sc, unit;
    size_t i;
    int ex;
    if (n == 0) { x0 = y0 = -1.0; x1 = y1 = 1.0; }
    for (i = 0; i < n; ++i) {
        double xa = s[i].x0 < s[i].x1 ? s[i].x0 : s[i].x1, xb = s[i].x0 < s[i].x1 ? s[i].x1 : s[i].x0;
        double ya = s[i].y0 < s[i].y1 ? s[i].y0 : s[i].y1, yb = s[i].y0 < s[i].y1 ? s[i].y1 : s[i].y0;
        if (i == 0 || xa < x0) x0 = xa;
        if (i == 0 || ya < y0) y0 = ya;
        if (i == 0 || xb > x1) x1 = xb;
        if (i == 0 || yb > y1) y1 = yb;
    }
    diag = psimp__kin_hypot(x1 - x0, y1 - y0);
    if (!(diag > 0.0)) diag = 1.0;
    m = margin > 0.0 ? margin : 0.05 * diag;
    x0 -= m; y0 -= m; x1 += m; y1 += m;
    if (!(x1 - x0 > 1e-9 * diag)) { x0 -= 1e-3 * diag; x1 += 1e-3 * diag; }
    if (!(y1 - y0 > 1e-9 * diag)) { y0 -= 1e-3 * diag; y1 += 1e-3 * diag; }
    cx = 0.5 * (x0 + x1); cy = 0.5 * (y0 + y1);
    sc = 0.5 * psimp__kin_hypot(x1 - x0, y1 - y0);
    out->frame.cx = cx; out->frame.cy = cy; out->frame.scale = sc;
    out->box[0] = x0; out->box[1] = y0; out->box[2] = x1; out->box[3] = y1;
    (void)frexp(sc, &ex);
    k->ssc = ldexp(1.0, ex);                 /* sc <= ssc < 2 sc */
    unit = ldexp(1.0, ex - 12);
    k->scx = floor(cx / unit + 0.5) * unit;  /* centre rounded to ssc / 4096 */
    k->scy = floor(cy / unit + 0.5) * unit;
    k->ox = (k->scx - cx) / sc; k->oy = (k->scy - cy) / sc; k->osc = k->ssc / sc;
    k->bx0 = psimp_exact_snap((x0 - k->scx) / k->ssc); k->by0 = psimp_exact_snap((y0 - k->scy) / k->ssc);
    k->bx1 = psimp_exact_snap((x1 - k->scx) / k->ssc); k->by1 = psimp_exact_snap((y1 - k->scy) / k->ssc);
}
static double psimp__kin_clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

static void psimp__kin_free(psimp__kin *k)
{
    psimp__free(k->ac, k->lines, k->nlines * sizeof(psimp__kin_line));
    psimp__free(k->ac, k->pieces, k->nseg * sizeof(psimp__kin_piece));
    psimp__free(k->ac, k->ends, k->nends * sizeof(psimp__kin_end));
    psimp__free(k->ac, k->cell_head, k->gw * k->gh * sizeof(psimp_index));
    psimp__free(k->ac, k->cell_dir, k->gw * k->gh * sizeof(psimp_index));
    psimp__free(k->ac, k->entries, k->centries * sizeof(psimp__kin_entry));
    psimp__free(k->ac, k->line_stamp, k->nlines * sizeof(psimp_index));
    psimp__free(k->ac, k->heap, k->cheap * sizeof(psimp__kin_event));
    psimp__free(k->ac, k->recs, k->crecs * sizeof(psimp__kin_rec));
    psimp__free(k->ac, k->pairs, k->cpairs * sizeof(uint64_t));
}

/* The whole computation; grid_max bounds the grid side (1 gives the all-pairs reference). */
static psimp_result psimp__kin_partition(const psimp_segment2 *segments, size_t segment_count,
                                         const psimp_kinetic_options *opt, psimp_partition *out, psimp_diag *diag,
                                         size_t grid_max)
{
    psimp_kinetic_options o = opt ? *opt : psimp_kinetic_options_default();
    psimp__kin k;
    psimp__kin_work w;
    psimp__kin_bw b;
    psimp_result r = PSIMP_OK;
    size_t i, n = segment_count, skipped = 0, nf = 0;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    memset(&k, 0, sizeof(k)); memset(&w, 0, sizeof(w)); memset(&b, 0, sizeof(b));
    out->alloc_ctx = o.alloc_ctx;
    if ((n && !segments) || o.crossings < 0 || !(o.box_margin >= 0.0) || !(o.crossing_time_threshold >= 0.0) ||
        !psimp__isfinite(o.box_margin) || !psimp__isfinite(o.crossing_time_threshold))
        return PSIMP_ERR_INVALID_ARGUMENT;
    if (n > 0x3FFFFFFFu) return PSIMP_ERR_TOO_LARGE;
    for (i = 0; i < n; ++i) {
        const psimp_segment2 *s = &segments[i];
        if (!psimp__isfinite(s->x0) || !psimp__isfinite(s->y0) || !psimp__isfinite(s->x1) || !psimp__isfinite(s->y1)) {
            psimp__kin_diag_nonfinite(diag, i);
            return PSIMP_ERR_NONFINITE;
        }
        if (o.speeds && !(o.speeds[i] > 0.0 && psimp__isfinite(o.speeds[i]))) return PSIMP_ERR_INVALID_ARGUMENT;
    }
    k.ac = o.alloc_ctx; k.nseg = n; k.K = o.crossings; k.err = PSIMP_OK;
    psimp__kin_frame(segments, n, o.box_margin, out, &k);
    if (!(out->frame.scale > 0.0) || !psimp__isfinite(out->frame.scale * 4.0) || !psimp__isfinite(k.ssc) ||
        !(k.bx1 > k.bx0 && k.by1 > k.by0)) {
        psimp__diag_set(diag, 0, 0, "coordinates too large or too small for the normalized frame");
        memset(out, 0, sizeof(*out));
        return PSIMP_ERR_TOO_LARGE;
    }
    k.thr = o.crossing_time_threshold / k.ssc;
    w.sn = PSIMP__CAST(double *, psimp__alloc_array(k.ac, 4 * n, sizeof(double)));
    w.seg_line = PSIMP__CAST(psimp_index *, psimp__alloc_array(k.ac, n, sizeof(psimp_index)));
    if (n && (!w.sn || !w.seg_line)) { r = PSIMP_ERR_OUT_OF_MEMORY; goto done; }
    for (i = 0; i < n; ++i) {
        const psimp_segment2 *s = &segments[i];
        double *q = w.sn + 4 * i;
        q[0] = psimp__kin_clamp(psimp_exact_snap((s->x0 - k.scx) / k.ssc), k.bx0, k.bx1);
        q[1] = psimp__kin_clamp(psimp_exact_snap((s->y0 - k.scy) / k.ssc), k.by0, k.by1);
        q[2] = psimp__kin_clamp(psimp_exact_snap((s->x1 - k.scx) / k.ssc), k.bx0, k.bx1);
        q[3] = psimp__kin_clamp(psimp_exact_snap((s->y1 - k.scy) / k.ssc), k.by0, k.by1);
    }
    if ((r = psimp__kin_group_lines(&k, &w, n, &skipped)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_members(&k, &w, n)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_classes(&k, &w)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_pieces(&k, &w, n, o.speeds)) != PSIMP_OK) goto done;
    psimp__kin_init_ends(&k);
    if ((r = psimp__kin_start(&k, grid_max)) != PSIMP_OK) goto done;
    /* the four box corners */
    for (i = 0; i < 4; ++i) psimp__kin_record(&k, (psimp_index)i, (psimp_index)((i + 1) & 3));
    if ((r = psimp__kin_run(&k, &o)) != PSIMP_OK) goto done;
    if (o.progress && o.progress(o.progress_user, "kinetic", 0.9)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if ((r = psimp__kin_vertices(&k, &b)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_edges(&k, &b)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_faces(&k, &b, &nf)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_output_cells(&k, &b, nf, out)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_output_lines(&k, &w, segments, n, out)) != PSIMP_OK) goto done;
    if ((r = psimp__kin_contract(k.ac, out)) != PSIMP_OK) goto done;
    if (o.progress && o.progress(o.progress_user, "kinetic", 1.0)) { r = PSIMP_ERR_CANCELLED; goto done; }
    if (diag) diag->skipped = skipped;
done:
    psimp__kin_bw_free(k.ac, &b);
    psimp__kin_work_free(k.ac, &w, n);
    psimp__kin_free(&k);
    if (r != PSIMP_OK) {
        psimp_partition_free(out);
        memset(out, 0, sizeof(*out));
    }
    return r;
}

PSIMP_API psimp_result psimp_kinetic_partition(const psimp_segment2 *segments, size_t segment_count,
                                               const psimp_kinetic_options *opt, psimp_partition *out,
                                               psimp_diag *diag)
{
    return psimp__kin_partition(segments, segment_count, opt, out, diag, 2048);
}
