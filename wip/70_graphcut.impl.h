/* =========================================================================
 * >>graphcut   Max-flow and alpha-expansion (paper section 7, [BVZ01])     [impl]
 * ========================================================================= */
/* Max-flow: Boykov-Kolmogorov (PAMI 2004) as in Kolmogorov's maxflow 3: a source tree and a
 * sink tree grown from active nodes in FIFO order, augmentation where they touch, adoption of
 * orphans with the timestamp/distance heuristic; one greedy pass first saturates the paths
 * s -> i -> j -> t. Arcs are sorted by tail before a solve (contiguous per node; sisters
 * explicit). No recursion; the orphan list needs <= node_count slots per adoption phase.
 * Expansion of alpha: x_i = 1 (sink side) means "switch to alpha"; the network holds every node
 * that may take alpha (those that have it are isolated, weight 0), neighbours outside it are
 * constants. Ties go to "keep": only nodes that still reach the sink switch. The gain of a move
 * is recomputed from the true costs and the move kept only if it lowers the energy beyond
 * rounding. When memory allows, each label keeps its network between its moves and only the
 * terms of changed nodes are updated in the residual network, reusing flow and search trees
 * (Kohli-Torr dynamic cuts, the "recycle" of Alahari-Kohli-Torr): the later cycles, where few
 * labels change, then cost a fraction of a fresh max-flow. Each move stays exactly optimal. */

#define PSIMP__MF_TERMINAL ((psimp_index)0xFFFFFFFEu)
#define PSIMP__MF_ORPHAN ((psimp_index)0xFFFFFFFDu)
#define PSIMP__MF_MAX_NODES ((size_t)0xFFFFFFFCu)
#define PSIMP__MF_MAX_ARCS ((size_t)0xFFFFFFFCu)

struct psimp__maxflow_node {
    psimp_index first;       /* first outgoing arc once compact; node i's arcs end at nodes[i + 1].first */
    psimp_index parent;      /* arc to the parent, PSIMP__MF_TERMINAL, PSIMP__MF_ORPHAN, or NONE (free) */
    psimp_index next_active; /* NONE: not active; itself: last of the queue */
    psimp_index ts;          /* time of the last distance check */
    psimp_index dist;        /* distance to the terminal, valid when ts is recent */
    unsigned char is_sink;   /* tree of the node when parent != NONE */
    unsigned char is_marked; /* in the list of nodes changed since the last solve */
    double tr_cap;           /* > 0: residual s -> node; < 0: residual node -> t */
};
struct psimp__maxflow_arc {
    psimp_index head, sister;
    double r_cap;
};

/* State of one solve. */
typedef struct psimp__mf_run {
    struct psimp__maxflow_node *nodes;
    struct psimp__maxflow_arc *arcs;
    psimp_index *orphans;
    size_t orphan_head, orphan_tail;
    psimp_index queue_first, queue_last;
    psimp_index time;
    double flow;
} psimp__mf_run;

/* Node arrays hold capacity + 1 entries (the sentinel that ends the last node's arcs). */
static void psimp__maxflow_free_arrays(psimp_maxflow *mf)
{
    void *c = mf->alloc_ctx;
    if (mf->nodes) psimp__free(c, mf->nodes, (mf->node_capacity + 1) * sizeof(*mf->nodes));
    psimp__free(c, mf->orphans, mf->node_capacity * sizeof(*mf->orphans));
    psimp__free(c, mf->arcs, mf->arc_capacity * sizeof(*mf->arcs));
    psimp__free(c, mf->arcs_scratch, mf->arc_capacity * sizeof(*mf->arcs_scratch));
    psimp__free(c, mf->arc_pos, mf->arc_capacity * sizeof(*mf->arc_pos));
    psimp__free(c, mf->marked, mf->node_capacity * sizeof(*mf->marked));
}

/* Room for `nodes` nodes and `arcs` arcs: all arrays are replaced together or not at all. */
static psimp_result psimp__maxflow_reserve(psimp_maxflow *mf, size_t nodes, size_t arcs)
{
    psimp_maxflow t = *mf;
    void *c = mf->alloc_ctx;
    if (nodes > PSIMP__MF_MAX_NODES || arcs > PSIMP__MF_MAX_ARCS) return PSIMP_ERR_TOO_LARGE;
    if (nodes <= mf->node_capacity && arcs <= mf->arc_capacity && mf->nodes) return PSIMP_OK;
    t.node_capacity = nodes > mf->node_capacity ? (nodes > 2 * mf->node_capacity ? nodes : 2 * mf->node_capacity) : mf->node_capacity;
    t.arc_capacity = arcs > mf->arc_capacity ? (arcs > 2 * mf->arc_capacity ? arcs : 2 * mf->arc_capacity) : mf->arc_capacity;
    if (t.node_capacity > PSIMP__MF_MAX_NODES) t.node_capacity = nodes;
    if (t.arc_capacity > PSIMP__MF_MAX_ARCS) t.arc_capacity = arcs;
    t.nodes = PSIMP__CAST(struct psimp__maxflow_node *, psimp__alloc_array(c, t.node_capacity + 1, sizeof(*t.nodes)));
    t.orphans = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.node_capacity, sizeof(*t.orphans)));
    t.arcs = PSIMP__CAST(struct psimp__maxflow_arc *, psimp__alloc_array(c, t.arc_capacity, sizeof(*t.arcs)));
    t.arcs_scratch = PSIMP__CAST(struct psimp__maxflow_arc *, psimp__alloc_array(c, t.arc_capacity, sizeof(*t.arcs)));
    t.arc_pos = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.arc_capacity, sizeof(*t.arc_pos)));
    t.marked = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, t.node_capacity, sizeof(*t.marked)));
    if (!t.nodes || (t.node_capacity && (!t.orphans || !t.marked)) || (t.arc_capacity && (!t.arcs || !t.arcs_scratch || !t.arc_pos))) {
        psimp__maxflow_free_arrays(&t);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (mf->node_count) memcpy(t.nodes, mf->nodes, (mf->node_count + 1) * sizeof(*t.nodes));
    if (mf->arc_count) memcpy(t.arcs, mf->arcs, mf->arc_count * sizeof(*t.arcs));
    if (mf->marked_count) memcpy(t.marked, mf->marked, mf->marked_count * sizeof(*t.marked));
    psimp__maxflow_free_arrays(mf);
    *mf = t;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_maxflow_init(psimp_maxflow *mf, size_t node_hint, size_t edge_hint, void *alloc_ctx)
{
    psimp_result r;
    size_t arcs;
    if (!mf) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(mf, 0, sizeof(*mf));
    mf->alloc_ctx = alloc_ctx;
    if (!psimp__size_mul(edge_hint, 2, &arcs)) return PSIMP_ERR_TOO_LARGE;
    r = psimp__maxflow_reserve(mf, node_hint, arcs);
    if (r != PSIMP_OK) psimp_maxflow_free(mf);
    return r;
}

PSIMP_API void psimp_maxflow_free(psimp_maxflow *mf)
{
    void *ctx;
    if (!mf) return;
    ctx = mf->alloc_ctx;
    psimp__maxflow_free_arrays(mf);
    memset(mf, 0, sizeof(*mf));
    mf->alloc_ctx = ctx;
}

PSIMP_API void psimp_maxflow_clear(psimp_maxflow *mf)
{
    if (!mf) return;
    mf->node_count = 0;
    mf->arc_count = 0;
    mf->marked_count = 0;
    mf->flow = 0.0;
    mf->solved = 0;
    mf->compact = 0;
}

PSIMP_API psimp_result psimp_maxflow_add_node(psimp_maxflow *mf, size_t count, psimp_index *out_first)
{
    psimp_result r;
    size_t i, need;
    if (!mf) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!psimp__size_add(mf->node_count, count, &need)) return PSIMP_ERR_TOO_LARGE;
    r = psimp__maxflow_reserve(mf, need, mf->arc_count);
    if (r != PSIMP_OK) return r;
    for (i = mf->node_count; i < need; ++i) {
        struct psimp__maxflow_node *n = &mf->nodes[i];
        n->first = 0;
        n->parent = PSIMP_NONE;
        n->next_active = PSIMP_NONE;
        n->ts = 0;
        n->dist = 0;
        n->is_sink = 0;
        n->is_marked = 0;
        n->tr_cap = 0.0;
    }
    if (out_first) *out_first = (psimp_index)mf->node_count;
    mf->node_count = need;
    mf->solved = 0;
    return PSIMP_OK;
}

/* Appends the arc pair u -> v (cap), v -> u (rev_cap); room must be reserved. */
static void psimp__maxflow_push_edge(psimp_maxflow *mf, psimp_index u, psimp_index v, double cap, double rev_cap)
{
    psimp_index a = (psimp_index)mf->arc_count;
    struct psimp__maxflow_arc *arcs = mf->arcs;
    arcs[a].head = v;
    arcs[a].sister = a + 1;
    arcs[a].r_cap = cap;
    arcs[a + 1].head = u;
    arcs[a + 1].sister = a;
    arcs[a + 1].r_cap = rev_cap;
    mf->arc_count += 2;
    mf->compact = 0;
}

PSIMP_API psimp_result psimp_maxflow_add_edge(psimp_maxflow *mf, psimp_index u, psimp_index v, double cap, double rev_cap)
{
    psimp_result r;
    if (!mf || u >= mf->node_count || v >= mf->node_count) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!psimp__isfinite(cap) || !psimp__isfinite(rev_cap)) return PSIMP_ERR_NONFINITE;
    if (cap < 0.0 || rev_cap < 0.0) return PSIMP_ERR_INVALID_ARGUMENT;
    if (u == v) return PSIMP_OK;
    if (mf->arc_count + 2 > mf->arc_capacity) {
        r = psimp__maxflow_reserve(mf, mf->node_count, mf->arc_count + 2);
        if (r != PSIMP_OK) return r;
    }
    psimp__maxflow_push_edge(mf, u, v, cap, rev_cap);
    mf->solved = 0;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_maxflow_add_tweights(psimp_maxflow *mf, psimp_index u, double cap_source, double cap_sink)
{
    double delta;
    if (!mf || u >= mf->node_count) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!psimp__isfinite(cap_source) || !psimp__isfinite(cap_sink)) return PSIMP_ERR_NONFINITE;
    delta = mf->nodes[u].tr_cap;
    if (delta > 0.0) cap_source += delta;
    else cap_sink -= delta;
    mf->flow += cap_source < cap_sink ? cap_source : cap_sink;
    mf->nodes[u].tr_cap = cap_source - cap_sink;
    mf->solved = 0;
    return PSIMP_OK;
}

/* Sorts the arcs by tail (stable), fixing sisters: node i's arcs become
 * [nodes[i].first, nodes[i + 1].first). Uses `dist` as a cursor (reset by the solve). */
static void psimp__mf_compact(psimp_maxflow *mf)
{
    struct psimp__maxflow_node *nodes = mf->nodes;
    struct psimp__maxflow_arc *arcs = mf->arcs, *out = mf->arcs_scratch;
    psimp_index *pos = mf->arc_pos;
    size_t i, n = mf->node_count, m = mf->arc_count;
    for (i = 0; i <= n; ++i) nodes[i].first = 0;
    for (i = 0; i < m; ++i) nodes[arcs[arcs[i].sister].head + 1].first++;
    for (i = 0; i < n; ++i) { nodes[i + 1].first += nodes[i].first; nodes[i].dist = nodes[i].first; }
    for (i = 0; i < m; ++i) pos[i] = nodes[arcs[arcs[i].sister].head].dist++;
    for (i = 0; i < m; ++i) {
        struct psimp__maxflow_arc *o = &out[pos[i]];
        o->head = arcs[i].head;
        o->sister = pos[arcs[i].sister];
        o->r_cap = arcs[i].r_cap;
    }
    mf->arcs = out;
    mf->arcs_scratch = arcs;
    mf->compact = 1;
}

static void psimp__mf_set_active(psimp__mf_run *run, psimp_index i)
{
    if (run->nodes[i].next_active != PSIMP_NONE) return;
    if (run->queue_last != PSIMP_NONE) run->nodes[run->queue_last].next_active = i;
    else run->queue_first = i;
    run->queue_last = i;
    run->nodes[i].next_active = i;
}

/* Pops the next active node that is still in a tree, or NONE. */
static psimp_index psimp__mf_next_active(psimp__mf_run *run)
{
    psimp_index i;
    for (;;) {
        i = run->queue_first;
        if (i == PSIMP_NONE) return PSIMP_NONE;
        if (run->nodes[i].next_active == i) run->queue_first = run->queue_last = PSIMP_NONE;
        else run->queue_first = run->nodes[i].next_active;
        run->nodes[i].next_active = PSIMP_NONE;
        if (run->nodes[i].parent != PSIMP_NONE) return i;
    }
}

static void psimp__mf_set_orphan(psimp__mf_run *run, psimp_index i)
{
    run->nodes[i].parent = PSIMP__MF_ORPHAN;
    run->orphans[run->orphan_tail++] = i;
}

static void psimp__mf_augment(psimp__mf_run *run, psimp_index middle)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    struct psimp__maxflow_arc *arcs = run->arcs;
    psimp_index i, a, ms = arcs[middle].sister;
    double b = arcs[middle].r_cap;
    for (i = arcs[ms].head;; i = arcs[a].head) { /* source tree: bottleneck */
        a = nodes[i].parent;
        if (a == PSIMP__MF_TERMINAL) break;
        if (b > arcs[arcs[a].sister].r_cap) b = arcs[arcs[a].sister].r_cap;
    }
    if (b > nodes[i].tr_cap) b = nodes[i].tr_cap;
    for (i = arcs[middle].head;; i = arcs[a].head) { /* sink tree */
        a = nodes[i].parent;
        if (a == PSIMP__MF_TERMINAL) break;
        if (b > arcs[a].r_cap) b = arcs[a].r_cap;
    }
    if (b > -nodes[i].tr_cap) b = -nodes[i].tr_cap;

    arcs[ms].r_cap += b;
    arcs[middle].r_cap -= b;
    for (i = arcs[ms].head;; i = arcs[a].head) {
        psimp_index s;
        a = nodes[i].parent;
        if (a == PSIMP__MF_TERMINAL) break;
        s = arcs[a].sister;
        arcs[a].r_cap += b;
        arcs[s].r_cap -= b;
        if (arcs[s].r_cap <= 0.0) { arcs[s].r_cap = 0.0; psimp__mf_set_orphan(run, i); }
    }
    nodes[i].tr_cap -= b;
    if (nodes[i].tr_cap <= 0.0) { nodes[i].tr_cap = 0.0; psimp__mf_set_orphan(run, i); }
    for (i = arcs[middle].head;; i = arcs[a].head) {
        a = nodes[i].parent;
        if (a == PSIMP__MF_TERMINAL) break;
        arcs[arcs[a].sister].r_cap += b;
        arcs[a].r_cap -= b;
        if (arcs[a].r_cap <= 0.0) { arcs[a].r_cap = 0.0; psimp__mf_set_orphan(run, i); }
    }
    nodes[i].tr_cap += b;
    if (nodes[i].tr_cap >= 0.0) { nodes[i].tr_cap = 0.0; psimp__mf_set_orphan(run, i); }
    run->flow += b;
}

/* Distance from the head of a0 to its terminal through valid parents, or PSIMP_NONE when the
 * chain meets an orphan; marks the chain with the current time. */
static psimp_index psimp__mf_origin(psimp__mf_run *run, psimp_index a0)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    const struct psimp__maxflow_arc *arcs = run->arcs;
    psimp_index j = arcs[a0].head, a, d = 0;
    for (;;) {
        if (nodes[j].ts == run->time) { d += nodes[j].dist; break; }
        a = nodes[j].parent;
        d++;
        if (a == PSIMP__MF_TERMINAL) { nodes[j].ts = run->time; nodes[j].dist = 1; break; }
        if (a == PSIMP__MF_ORPHAN) return PSIMP_NONE;
        j = arcs[a].head;
    }
    for (j = arcs[a0].head; nodes[j].ts != run->time; j = arcs[nodes[j].parent].head) {
        nodes[j].ts = run->time;
        nodes[j].dist = d--;
    }
    return nodes[arcs[a0].head].dist;
}

/* Finds a new parent for orphan i in its own tree, or frees it (and orphans its children). */
static void psimp__mf_adopt(psimp__mf_run *run, psimp_index i)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    const struct psimp__maxflow_arc *arcs = run->arcs;
    int sink = nodes[i].is_sink;
    psimp_index a0, a, j, d, d_min = PSIMP_NONE, a0_min = PSIMP_NONE, end = nodes[i + 1].first;
    for (a0 = nodes[i].first; a0 < end; ++a0) {
        if ((sink ? arcs[a0].r_cap : arcs[arcs[a0].sister].r_cap) <= 0.0) continue;
        j = arcs[a0].head;
        if (nodes[j].is_sink != sink || nodes[j].parent == PSIMP_NONE) continue;
        d = psimp__mf_origin(run, a0);
        if (d != PSIMP_NONE && d < d_min) { a0_min = a0; d_min = d; }
    }
    nodes[i].parent = a0_min;
    if (a0_min != PSIMP_NONE) {
        nodes[i].ts = run->time;
        nodes[i].dist = d_min + 1;
        return;
    }
    for (a0 = nodes[i].first; a0 < end; ++a0) {
        j = arcs[a0].head;
        a = nodes[j].parent;
        if (nodes[j].is_sink != sink || a == PSIMP_NONE) continue;
        if ((sink ? arcs[a0].r_cap : arcs[arcs[a0].sister].r_cap) > 0.0) psimp__mf_set_active(run, j);
        if (a != PSIMP__MF_TERMINAL && a != PSIMP__MF_ORPHAN && arcs[a].head == i) psimp__mf_set_orphan(run, j);
    }
}

/* Grows the tree of active node i by one layer; returns the arc from the source tree to the
 * sink tree when the trees meet, else PSIMP_NONE. */
static psimp_index psimp__mf_grow(psimp__mf_run *run, psimp_index i)
{
    struct psimp__maxflow_node *nodes = run->nodes;
    const struct psimp__maxflow_arc *arcs = run->arcs;
    struct psimp__maxflow_node *ni = &nodes[i];
    psimp_index a, j, end = nodes[i + 1].first;
    int sink = ni->is_sink;
    for (a = ni->first; a < end; ++a) {
        struct psimp__maxflow_node *nj;
        if ((sink ? arcs[arcs[a].sister].r_cap : arcs[a].r_cap) <= 0.0) continue;
        j = arcs[a].head;
        nj = &nodes[j];
        if (nj->parent == PSIMP_NONE) {
            nj->is_sink = (unsigned char)sink;
            nj->parent = arcs[a].sister;
            nj->ts = ni->ts;
            nj->dist = ni->dist + 1;
            psimp__mf_set_active(run, j);
        } else if (nj->is_sink != sink) {
            return sink ? arcs[a].sister : a;
        } else if (nj->ts <= ni->ts && nj->dist > ni->dist) {
            nj->parent = arcs[a].sister;
            nj->ts = ni->ts;
            nj->dist = ni->dist + 1;
        }
    }
    return PSIMP_NONE;
}

/* Saturates the paths s -> i -> j -> t of one arc before the trees are built: on expansion
 * graphs (every node has a terminal arc) this is much of the flow, at a fraction of the cost of
 * the tree machinery (no orphans). Exact: `d` is one of the three values, so one becomes 0. */
static double psimp__mf_greedy(psimp_maxflow *mf)
{
    struct psimp__maxflow_node *nodes = mf->nodes;
    struct psimp__maxflow_arc *arcs = mf->arcs;
    double flow = 0.0;
    size_t i;
    for (i = 0; i < mf->node_count; ++i) {
        psimp_index a, end = nodes[i + 1].first;
        if (nodes[i].tr_cap <= 0.0) continue;
        for (a = nodes[i].first; a < end; ++a) {
            struct psimp__maxflow_node *nj = &nodes[arcs[a].head];
            double d = nodes[i].tr_cap;
            if (nj->tr_cap >= 0.0 || arcs[a].r_cap <= 0.0) continue;
            if (d > arcs[a].r_cap) d = arcs[a].r_cap;
            if (d > -nj->tr_cap) d = -nj->tr_cap;
            nodes[i].tr_cap = d == nodes[i].tr_cap ? 0.0 : nodes[i].tr_cap - d;
            nj->tr_cap = d == -nj->tr_cap ? 0.0 : nj->tr_cap + d;
            arcs[a].r_cap = d == arcs[a].r_cap ? 0.0 : arcs[a].r_cap - d;
            arcs[arcs[a].sister].r_cap += d;
            flow += d;
            if (nodes[i].tr_cap <= 0.0) break;
        }
    }
    return flow;
}

/* The BK main loop: grow, augment, adopt until no node is active. */
static void psimp__mf_loop(psimp__mf_run *run)
{
    psimp_index i, a, current = PSIMP_NONE;
    for (;;) {
        i = current;
        if (i != PSIMP_NONE) {
            run->nodes[i].next_active = PSIMP_NONE;
            if (run->nodes[i].parent == PSIMP_NONE) i = PSIMP_NONE;
        }
        if (i == PSIMP_NONE) {
            i = psimp__mf_next_active(run);
            if (i == PSIMP_NONE) break;
        }
        a = psimp__mf_grow(run, i);
        run->time++;
        if (a == PSIMP_NONE) { current = PSIMP_NONE; continue; }
        run->nodes[i].next_active = i; /* keep i active without queueing it twice */
        current = i;
        psimp__mf_augment(run, a);
        while (run->orphan_head < run->orphan_tail) psimp__mf_adopt(run, run->orphans[run->orphan_head++]);
        run->orphan_head = run->orphan_tail = 0;
    }
}

static void psimp__mf_run_init(psimp__mf_run *run, psimp_maxflow *mf)
{
    run->nodes = mf->nodes;
    run->arcs = mf->arcs;
    run->orphans = mf->orphans;
    run->orphan_head = run->orphan_tail = 0;
    run->queue_first = run->queue_last = PSIMP_NONE;
    run->time = mf->time;
    run->flow = mf->flow;
}

PSIMP_API psimp_result psimp_maxflow_solve(psimp_maxflow *mf, double *out_flow)
{
    psimp__mf_run run;
    size_t k;
    if (out_flow) *out_flow = 0.0;
    if (!mf) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!mf->nodes) { mf->solved = 1; if (out_flow) *out_flow = mf->flow; return PSIMP_OK; }
    if (!mf->compact) psimp__mf_compact(mf);
    mf->time = 0;
    psimp__mf_run_init(&run, mf);
    run.flow += psimp__mf_greedy(mf);
    for (k = 0; k < mf->node_count; ++k) {
        struct psimp__maxflow_node *n = &run.nodes[k];
        n->next_active = PSIMP_NONE;
        n->ts = 0;
        n->dist = 1;
        n->parent = PSIMP_NONE;
        n->is_marked = 0;
        if (n->tr_cap != 0.0) {
            n->is_sink = (unsigned char)(n->tr_cap < 0.0);
            n->parent = PSIMP__MF_TERMINAL;
            psimp__mf_set_active(&run, (psimp_index)k);
        }
    }
    mf->marked_count = 0;
    psimp__mf_loop(&run);
    mf->flow = run.flow;
    mf->time = run.time;
    mf->solved = 1;
    if (out_flow) *out_flow = run.flow;
    return PSIMP_OK;
}

/* ---- incremental changes of a solved network (search trees and flow reused, as in
 * Kohli and Torr's dynamic graph cuts): change residuals, mark the nodes, solve again. ---- */
static void psimp__mf_mark(psimp_maxflow *mf, psimp_index i)
{
    if (mf->nodes[i].is_marked) return;
    mf->nodes[i].is_marked = 1;
    mf->marked[mf->marked_count++] = i;
}

/* Adds delta to the terminal weight (cap_source - cap_sink) of node i. */
static void psimp__mf_change_tr(psimp_maxflow *mf, psimp_index i, double delta)
{
    mf->nodes[i].tr_cap += delta;
    psimp__mf_mark(mf, i);
}

/* Adds delta to the capacity of arc a. When the flow on it exceeds the new capacity, the
 * excess goes through the terminals of its two ends (a constant change of every cut). */
static void psimp__mf_change_cap(psimp_maxflow *mf, psimp_index a, double delta)
{
    struct psimp__maxflow_arc *arcs = mf->arcs;
    psimp_index sis = arcs[a].sister, i = arcs[sis].head, j = arcs[a].head;
    double r = arcs[a].r_cap + delta;
    if (r < 0.0) {
        arcs[a].r_cap = 0.0;
        arcs[sis].r_cap += r;
        if (arcs[sis].r_cap < 0.0) arcs[sis].r_cap = 0.0; /* rounding */
        mf->nodes[i].tr_cap -= r;
        mf->nodes[j].tr_cap += r;
    } else {
        arcs[a].r_cap = r;
    }
    psimp__mf_mark(mf, i);
    psimp__mf_mark(mf, j);
}

/* Re-roots the marked nodes (Kolmogorov's maxflow 3, reuse_trees), then the main loop. */
static void psimp__mf_solve_reuse(psimp_maxflow *mf)
{
    psimp__mf_run run;
    struct psimp__maxflow_node *nodes = mf->nodes;
    const struct psimp__maxflow_arc *arcs;
    size_t k;
    psimp__mf_run_init(&run, mf);
    arcs = run.arcs;
    run.time++;
    for (k = 0; k < mf->marked_count; ++k) {
        psimp_index i = mf->marked[k], a, end = nodes[i + 1].first;
        int sink;
        nodes[i].is_marked = 0;
        psimp__mf_set_active(&run, i);
        if (nodes[i].tr_cap == 0.0) {
            if (nodes[i].parent != PSIMP_NONE && nodes[i].parent != PSIMP__MF_ORPHAN) psimp__mf_set_orphan(&run, i);
            continue;
        }
        sink = nodes[i].tr_cap < 0.0;
        if (nodes[i].parent == PSIMP_NONE || nodes[i].parent == PSIMP__MF_ORPHAN || nodes[i].is_sink != sink) {
            nodes[i].is_sink = (unsigned char)sink;
            for (a = nodes[i].first; a < end; ++a) {
                psimp_index j = arcs[a].head;
                if (nodes[j].is_marked) continue;
                if (nodes[j].parent == arcs[a].sister) psimp__mf_set_orphan(&run, j);
                if (nodes[j].parent != PSIMP_NONE && nodes[j].is_sink != sink &&
                    (sink ? arcs[arcs[a].sister].r_cap : arcs[a].r_cap) > 0.0)
                    psimp__mf_set_active(&run, j);
            }
        }
        nodes[i].parent = PSIMP__MF_TERMINAL;
        nodes[i].ts = run.time;
        nodes[i].dist = 1;
    }
    mf->marked_count = 0;
    while (run.orphan_head < run.orphan_tail) {
        psimp_index i = run.orphans[run.orphan_head++];
        if (nodes[i].parent == PSIMP__MF_ORPHAN) psimp__mf_adopt(&run, i);
    }
    run.orphan_head = run.orphan_tail = 0;
    psimp__mf_loop(&run);
    mf->time = run.time;
    mf->solved = 1;
}

PSIMP_API int psimp_maxflow_is_source_side(const psimp_maxflow *mf, psimp_index u)
{
    if (!mf || u >= mf->node_count) return 1;
    return !(mf->nodes[u].parent != PSIMP_NONE && mf->nodes[u].is_sink);
}

/* ---- alpha-expansion ---- */

PSIMP_API psimp_graphcut_options psimp_graphcut_options_default(void)
{
    psimp_graphcut_options o;
    memset(&o, 0, sizeof(o));
    o.max_cycles = 100;
    return o;
}

/* Pairwise cost of edge e with node `first` of the pair labelled la and the other lb. */
static double psimp__gc_pair(const psimp_graphcut_problem *p, psimp_index e, int i_is_u, psimp_index la, psimp_index lb)
{
    if (la == lb) return 0.0;
    if (!p->pairwise) return p->edge_weights ? p->edge_weights[e] : 1.0;
    return i_is_u ? p->pairwise(p->pairwise_user, e, la, lb) : p->pairwise(p->pairwise_user, e, lb, la);
}

/* Unary D_i(l), linear in the length of a sparse list. */
static double psimp__gc_unary(const psimp_graphcut_problem *p, size_t i, psimp_index l)
{
    psimp_index k;
    if (p->unary_dense) return p->unary_dense[i * p->label_count + l];
    for (k = p->unary_offsets[i]; k < p->unary_offsets[i + 1]; ++k)
        if (p->unary_labels[k] == l) return p->unary_costs[k];
    return p->unary_missing;
}

PSIMP_API double psimp_graphcut_energy(const psimp_graphcut_problem *p, const psimp_index *labels)
{
    double e = 0.0;
    size_t i;
    if (!p || (p->node_count && (!labels || !p->label_count))) return NAN;
    if (p->node_count && !p->unary_dense && !p->unary_offsets) return NAN;
    for (i = 0; i < p->node_count; ++i) {
        if (labels[i] >= p->label_count) return NAN;
        e += psimp__gc_unary(p, i, labels[i]);
    }
    for (i = 0; i < p->edge_count; ++i) {
        psimp_index u = p->edge_nodes[2 * i], v = p->edge_nodes[2 * i + 1];
        if (u >= p->node_count || v >= p->node_count) return NAN;
        e += psimp__gc_pair(p, (psimp_index)i, 1, labels[u], labels[v]);
    }
    return e;
}

/* 1 for NaN and -infinity (costs may be +infinity: forbidden). */
static int psimp__gc_bad_cost(double c) { return c != c || c < -DBL_MAX; }

static psimp_result psimp__gc_validate(const psimp_graphcut_problem *p, const psimp_index *labels)
{
    size_t i, n, nk;
    if (!p) return PSIMP_ERR_INVALID_ARGUMENT;
    n = p->node_count;
    if (n > PSIMP__MF_MAX_NODES || p->label_count > PSIMP__MF_MAX_NODES || p->edge_count > PSIMP__MF_MAX_ARCS / 2 - 1)
        return PSIMP_ERR_TOO_LARGE;
    if (n == 0) return p->edge_count ? PSIMP_ERR_INVALID_ARGUMENT : PSIMP_OK;
    if (!labels || p->label_count == 0) return PSIMP_ERR_INVALID_ARGUMENT;
    if (p->edge_count && !p->edge_nodes) return PSIMP_ERR_INVALID_ARGUMENT;
    if (p->unary_dense) {
        if (!psimp__size_mul(n, p->label_count, &nk)) return PSIMP_ERR_TOO_LARGE;
        for (i = 0; i < nk; ++i) if (psimp__gc_bad_cost(p->unary_dense[i])) return PSIMP_ERR_NONFINITE;
    } else {
        if (!p->unary_offsets) return PSIMP_ERR_INVALID_ARGUMENT;
        if (psimp__gc_bad_cost(p->unary_missing)) return PSIMP_ERR_NONFINITE;
        for (i = 0; i < n; ++i) if (p->unary_offsets[i + 1] < p->unary_offsets[i]) return PSIMP_ERR_INVALID_ARGUMENT;
        if (p->unary_offsets[n] > p->unary_offsets[0] && (!p->unary_labels || !p->unary_costs))
            return PSIMP_ERR_INVALID_ARGUMENT;
        for (i = p->unary_offsets[0]; i < p->unary_offsets[n]; ++i) {
            if (p->unary_labels[i] >= p->label_count) return PSIMP_ERR_INVALID_ARGUMENT;
            if (psimp__gc_bad_cost(p->unary_costs[i])) return PSIMP_ERR_NONFINITE;
        }
    }
    for (i = 0; i < 2 * p->edge_count; ++i) if (p->edge_nodes[i] >= n) return PSIMP_ERR_INVALID_ARGUMENT;
    if (!p->pairwise && p->edge_weights)
        for (i = 0; i < p->edge_count; ++i) if (!psimp__isfinite(p->edge_weights[i])) return PSIMP_ERR_NONFINITE;
    for (i = 0; i < n; ++i) if (labels[i] != PSIMP_NONE && labels[i] >= p->label_count) return PSIMP_ERR_INVALID_ARGUMENT;
    return PSIMP_OK;
}

/* The max-flow network of the expansion of one label: every node that may take the label (its
 * graph node gi), every edge between two of them as an arc from the lower node to the higher. */
typedef struct psimp__gc_net {
    psimp_maxflow mf;
    psimp_index *gmap;   /* node -> graph node, or NONE (n) */
    psimp_index *var;    /* graph node -> node (cap_nodes) */
    double *ac;          /* unary of the label per graph node */
    double *un0;         /* reuse: unary part of the terminal weight, as last set */
    psimp_index *labs;   /* reuse: the labelling the network reflects (n); edge terms are
                            recomputed from it rather than stored, to keep networks small */
    psimp_index *earc;   /* reuse: forward arc of each inner edge (m) */
    size_t nv, cap_nodes;
    int built;
} psimp__gc_net;

/* Working state of one psimp_graphcut_expand call. */
typedef struct psimp__gc {
    const psimp_graphcut_problem *p;
    void *ctx;
    size_t n, k, m, nnz;
    int missing_allowed;       /* unary_missing finite: every node may take every label */
    int reuse;                 /* one network per label, updated between moves */
    int potts;                 /* pairwise == NULL */
    psimp_index *adj_off, *adj; /* incident edges of each node (n + 1, 2m), by edge index */
    psimp_index *lab_off, *lab_node; /* candidate nodes of each label (k + 1, nnz), by node */
    double *lab_cost;
    double *cur;               /* unary of the current label (n) */
    double *scratch_cost;      /* (n) */
    psimp_index *list;         /* (n) scratch */
    psimp_index *init;         /* labelling as given, restored on error (n) */
    psimp_index *start;        /* the starting labelling, kept if rounding made the result worse (n) */
    size_t *last_try;          /* accepted-move count when each label was last tried (k) */
    psimp__gc_net *nets;       /* k networks when reusing, else 1 */
    size_t net_count;
} psimp__gc;

static void psimp__gc_net_free(const psimp__gc *g, psimp__gc_net *net)
{
    void *c = g->ctx;
    psimp__free(c, net->gmap, g->n * sizeof(psimp_index));
    psimp__free(c, net->var, net->cap_nodes * sizeof(psimp_index));
    psimp__free(c, net->ac, net->cap_nodes * sizeof(double));
    psimp__free(c, net->un0, net->cap_nodes * sizeof(double));
    psimp__free(c, net->labs, g->n * sizeof(psimp_index));
    psimp__free(c, net->earc, g->m * sizeof(psimp_index));
    psimp_maxflow_free(&net->mf);
}

static void psimp__gc_free(psimp__gc *g)
{
    void *c = g->ctx;
    size_t i;
    for (i = 0; i < g->net_count; ++i) psimp__gc_net_free(g, &g->nets[i]);
    psimp__free(c, g->nets, g->net_count * sizeof(psimp__gc_net));
    psimp__free(c, g->adj_off, (g->n + 1) * sizeof(psimp_index));
    psimp__free(c, g->adj, 2 * g->m * sizeof(psimp_index));
    psimp__free(c, g->lab_off, (g->k + 1) * sizeof(psimp_index));
    psimp__free(c, g->lab_node, g->nnz * sizeof(psimp_index));
    psimp__free(c, g->lab_cost, g->nnz * sizeof(double));
    psimp__free(c, g->cur, g->n * sizeof(double));
    psimp__free(c, g->scratch_cost, g->n * sizeof(double));
    psimp__free(c, g->list, g->n * sizeof(psimp_index));
    psimp__free(c, g->init, g->n * sizeof(psimp_index));
    psimp__free(c, g->start, g->n * sizeof(psimp_index));
    psimp__free(c, g->last_try, g->k * sizeof(size_t));
}

/* Incident edges of every node, counting sort by node (stable: by edge index). */
static void psimp__gc_build_adjacency(psimp__gc *g)
{
    const psimp_index *en = g->p->edge_nodes;
    size_t i;
    memset(g->adj_off, 0, (g->n + 1) * sizeof(psimp_index));
    for (i = 0; i < 2 * g->m; ++i) g->adj_off[en[i] + 1]++;
    for (i = 0; i < g->n; ++i) g->adj_off[i + 1] += g->adj_off[i];
    for (i = 0; i < 2 * g->m; ++i) g->adj[g->adj_off[en[i]]++] = (psimp_index)(i / 2);
    for (i = g->n; i > 0; --i) g->adj_off[i] = g->adj_off[i - 1];
    g->adj_off[0] = 0;
}

/* Number of unary entries that go into the label buckets (none for dense unaries, which are
 * read in place: a copy would only cost memory, hence page faults). */
static size_t psimp__gc_count_entries(const psimp_graphcut_problem *p)
{
    if (p->unary_dense) return 0;
    return p->node_count ? (size_t)(p->unary_offsets[p->node_count] - p->unary_offsets[0]) : 0;
}

/* Label buckets: for each label, its candidate nodes in increasing order with their costs:
 * every listed sparse entry (an INFINITY entry overrides a finite unary_missing). Dense: only
 * lab_off, whose differences count the finite entries of each label. Returns
 * PSIMP_ERR_INVALID_ARGUMENT for a label listed twice for a node. */
static psimp_result psimp__gc_build_buckets(psimp__gc *g)
{
    const psimp_graphcut_problem *p = g->p;
    size_t i, t, b, e;
    memset(g->lab_off, 0, (g->k + 1) * sizeof(psimp_index));
    for (i = 0; i < g->n; ++i) {
        if (p->unary_dense) {
            for (t = 0; t < g->k; ++t) g->lab_off[t + 1] += p->unary_dense[i * g->k + t] <= DBL_MAX;
        } else {
            for (t = p->unary_offsets[i]; t < p->unary_offsets[i + 1]; ++t) g->lab_off[p->unary_labels[t] + 1]++;
        }
    }
    for (t = 0; t < g->k; ++t) g->lab_off[t + 1] += g->lab_off[t];
    if (p->unary_dense) return PSIMP_OK;
    for (i = 0; i < g->n; ++i) {
        b = p->unary_dense ? 0 : p->unary_offsets[i];
        e = p->unary_dense ? g->k : p->unary_offsets[i + 1];
        for (t = b; t < e; ++t) {
            psimp_index l = p->unary_dense ? (psimp_index)t : p->unary_labels[t];
            double c = p->unary_dense ? p->unary_dense[i * g->k + t] : p->unary_costs[t];
            psimp_index pos;
            if (p->unary_dense && !(c <= DBL_MAX)) continue;
            pos = g->lab_off[l];
            g->lab_node[pos] = (psimp_index)i;
            g->lab_cost[pos] = c;
            g->lab_off[l] = pos + 1;
        }
    }
    for (t = g->k; t > 0; --t) g->lab_off[t] = g->lab_off[t - 1];
    g->lab_off[0] = 0;
    for (t = 0; t < g->k; ++t) /* nodes are increasing within a bucket: repeats are neighbours */
        for (i = (size_t)g->lab_off[t] + 1; i < g->lab_off[t + 1]; ++i)
            if (g->lab_node[i] == g->lab_node[i - 1]) return PSIMP_ERR_INVALID_ARGUMENT;
    return PSIMP_OK;
}

/* Cheapest allowed label of node i (ties to the lowest), or PSIMP_NONE. `mark` has room for the
 * longest sparse list + 1 and holds no value i + 1 on entry (it is used when unary_missing is
 * finite, to find the lowest unlisted label). */
static psimp_index psimp__gc_cheapest(const psimp__gc *g, size_t i, psimp_index *mark)
{
    const psimp_graphcut_problem *p = g->p;
    psimp_index best = PSIMP_NONE, l, t, b, e;
    double bc = HUGE_VAL, c;
    if (p->unary_dense) {
        for (l = 0; l < g->k; ++l) {
            c = p->unary_dense[i * g->k + l];
            if (c < bc) { bc = c; best = l; }
        }
        return best;
    }
    b = p->unary_offsets[i];
    e = p->unary_offsets[i + 1];
    for (t = b; t < e; ++t) {
        l = p->unary_labels[t];
        c = p->unary_costs[t];
        if (c < bc || (c == bc && c <= DBL_MAX && l < best)) { bc = c; best = l; }
        if (g->missing_allowed && l <= e - b) mark[l] = (psimp_index)(i + 1);
    }
    if (g->missing_allowed) {
        for (l = 0; l <= e - b && mark[l] == i + 1; ++l) {}
        if (l < g->k && (p->unary_missing < bc || (p->unary_missing == bc && l < best))) best = l;
    }
    return best;
}

/* Cost of edge e seen from node i (i_is_u: i is edge_nodes[2e]) with labels li and lj; Potts
 * inline (it is most of the work of a move). */
#define PSIMP__GC_PAIR(g, e, i_is_u, li, lj)                                                     \
    ((li) == (lj) ? 0.0                                                                        \
     : (g)->potts ? ((g)->p->edge_weights ? (g)->p->edge_weights[e] : 1.0)                     \
     : psimp__gc_pair((g)->p, (e), (i_is_u), (li), (lj)))

/* What edge e adds to the terminal weights (cost of switching minus cost of keeping) of its two
 * ends in the network of alpha (*cu for edge_nodes[2e], *cv for the other), and the capacity of
 * its arc lo -> hi when both ends are in it. With A = V(l_lo, l_hi), B = V(l_lo, alpha),
 * C = V(alpha, l_hi) and V(alpha, alpha) = 0:  E = A + (C - A) x_lo - C x_hi + (B + C - A)(1 - x_lo) x_hi.
 * B + C - A < 0 (not regular) is truncated: A is lowered to B + C for this move. An end outside
 * the network is a constant, so the edge is a unary of the other end. */
static void psimp__gc_edge_terms(const psimp__gc *g, const psimp__gc_net *net, psimp_index alpha, const psimp_index *labels,
                                 psimp_index e, double *cu, double *cv, double *cap)
{
    psimp_index u = g->p->edge_nodes[2 * e], v = g->p->edge_nodes[2 * e + 1], lu = labels[u], lv = labels[v];
    int inu = net->gmap[u] != PSIMP_NONE, inv = net->gmap[v] != PSIMP_NONE;
    *cu = *cv = *cap = 0.0;
    if (u == v) return;
    if (g->potts) { /* the same with V = w [labels differ], without the indirections */
        double w = g->p->edge_weights ? g->p->edge_weights[e] : 1.0;
        if (inu && inv) {
            double a = lu != lv ? w : 0.0, b = lu != alpha ? w : 0.0, c = lv != alpha ? w : 0.0, k;
            int lo_is_u = u < v;
            if (!lo_is_u) { double x = b; b = c; c = x; }
            k = b + c - a;
            if (k < 0.0) { a = b + c; k = 0.0; }
            *cap = k;
            *(lo_is_u ? cu : cv) = c - a;
            *(lo_is_u ? cv : cu) = -c;
        } else if (inu) {
            *cu = (lv != alpha ? w : 0.0) - (lu != lv ? w : 0.0);
        } else if (inv) {
            *cv = (lu != alpha ? w : 0.0) - (lu != lv ? w : 0.0);
        }
        return;
    }
    if (inu && inv) {
        int lo_is_u = u < v;
        psimp_index llo = lo_is_u ? lu : lv, lhi = lo_is_u ? lv : lu;
        double a = PSIMP__GC_PAIR(g, e, lo_is_u, llo, lhi), b = PSIMP__GC_PAIR(g, e, lo_is_u, llo, alpha);
        double c = PSIMP__GC_PAIR(g, e, lo_is_u, alpha, lhi), k = b + c - a;
        if (k < 0.0) { a = b + c; k = 0.0; }
        *cap = k;
        *(lo_is_u ? cu : cv) = c - a;
        *(lo_is_u ? cv : cu) = -c;
    } else if (inu) {
        *cu = PSIMP__GC_PAIR(g, e, 1, alpha, lv) - PSIMP__GC_PAIR(g, e, 1, lu, lv);
    } else if (inv) {
        *cv = PSIMP__GC_PAIR(g, e, 1, lu, alpha) - PSIMP__GC_PAIR(g, e, 1, lu, lv);
    }
}

/* Unary part of the terminal weight of node i (graph node gi). */
#define PSIMP__GC_UNARY_TR(g, net, alpha, labels, i, gi) \
    ((labels)[i] == (alpha) ? 0.0 : (net)->ac[gi] - (g)->cur[i])

/* Allocates the node arrays of a network for nv nodes. */
static psimp_result psimp__gc_net_alloc(psimp__gc *g, psimp__gc_net *net, size_t nv)
{
    void *c = g->ctx;
    size_t i;
    if (!net->gmap) {
        net->gmap = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->n, sizeof(psimp_index)));
        if (!net->gmap) return PSIMP_ERR_OUT_OF_MEMORY;
        for (i = 0; i < g->n; ++i) net->gmap[i] = PSIMP_NONE;
    }
    if (nv > net->cap_nodes) {
        size_t cap = g->reuse ? nv : g->n; /* the shared network takes the largest once */
        psimp__free(c, net->var, net->cap_nodes * sizeof(psimp_index));
        psimp__free(c, net->ac, net->cap_nodes * sizeof(double));
        psimp__free(c, net->un0, net->cap_nodes * sizeof(double));
        net->var = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, cap, sizeof(psimp_index)));
        net->ac = PSIMP__CAST(double *, psimp__alloc_array(c, cap, sizeof(double)));
        net->un0 = g->reuse ? PSIMP__CAST(double *, psimp__alloc_array(c, cap, sizeof(double))) : NULL;
        net->cap_nodes = cap;
        if (!net->var || !net->ac || (g->reuse && !net->un0)) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    if (g->reuse && !net->labs) {
        net->labs = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->n, sizeof(psimp_index)));
        net->earc = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, g->m, sizeof(psimp_index)));
        if (!net->labs || (g->m && !net->earc)) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    return PSIMP_OK;
}

/* Collects the nodes of the network of alpha (into net->var, net->ac, net->gmap); returns how
 * many: the nodes that may take alpha; a rebuilt network leaves out those that have it (they
 * are constants), a kept one needs them for later moves. */
#define PSIMP__GC_SKIP(g, labels, i, alpha) (!(g)->reuse && (labels)[i] == (alpha))
static size_t psimp__gc_net_nodes(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels, int count_only)
{
    const psimp_graphcut_problem *p = g->p;
    size_t nv = 0, i, t;
    if (p->unary_dense) {
        const double *col = p->unary_dense + alpha;
        for (i = 0; i < g->n; ++i) {
            double c = col[i * g->k];
            if (!(c <= DBL_MAX) || PSIMP__GC_SKIP(g, labels, i, alpha)) continue;
            if (!count_only) { net->gmap[i] = (psimp_index)nv; net->var[nv] = (psimp_index)i; net->ac[nv] = c; }
            nv++;
        }
        return nv;
    }
    if (g->missing_allowed) {
        for (i = 0; i < g->n; ++i) g->scratch_cost[i] = p->unary_missing;
        for (t = g->lab_off[alpha]; t < g->lab_off[alpha + 1]; ++t) g->scratch_cost[g->lab_node[t]] = g->lab_cost[t];
        for (i = 0; i < g->n; ++i) {
            if (!(g->scratch_cost[i] <= DBL_MAX) || PSIMP__GC_SKIP(g, labels, i, alpha)) continue;
            if (!count_only) { net->gmap[i] = (psimp_index)nv; net->var[nv] = (psimp_index)i; net->ac[nv] = g->scratch_cost[i]; }
            nv++;
        }
        return nv;
    }
    for (t = g->lab_off[alpha]; t < g->lab_off[alpha + 1]; ++t) {
        i = g->lab_node[t];
        if (!(g->lab_cost[t] <= DBL_MAX) || PSIMP__GC_SKIP(g, labels, i, alpha)) continue;
        if (!count_only) { net->gmap[i] = (psimp_index)nv; net->var[nv] = (psimp_index)i; net->ac[nv] = g->lab_cost[t]; }
        nv++;
    }
    return nv;
}

/* Allocates a network of `nodes` nodes and `arcs` arcs that are written directly in sorted
 * order (no sort buffers). */
static psimp_result psimp__mf_init_direct(psimp_maxflow *mf, size_t nodes, size_t arcs, void *c)
{
    memset(mf, 0, sizeof(*mf));
    mf->alloc_ctx = c;
    if (nodes > PSIMP__MF_MAX_NODES || arcs > PSIMP__MF_MAX_ARCS) return PSIMP_ERR_TOO_LARGE;
    mf->node_capacity = nodes;
    mf->arc_capacity = arcs;
    mf->nodes = PSIMP__CAST(struct psimp__maxflow_node *, psimp__alloc_array(c, nodes + 1, sizeof(*mf->nodes)));
    mf->orphans = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, nodes, sizeof(*mf->orphans)));
    mf->marked = PSIMP__CAST(psimp_index *, psimp__alloc_array(c, nodes, sizeof(*mf->marked)));
    mf->arcs = PSIMP__CAST(struct psimp__maxflow_arc *, psimp__alloc_array(c, arcs, sizeof(*mf->arcs)));
    if (!mf->nodes || (nodes && (!mf->orphans || !mf->marked)) || (arcs && !mf->arcs)) {
        psimp_maxflow_free(mf);
        return PSIMP_ERR_OUT_OF_MEMORY;
    }
    return PSIMP_OK;
}

/* Builds the network of alpha from scratch, its arcs directly sorted by tail, and solves it.
 * Two passes over the incident edges: degrees, then terms and arcs. */
static psimp_result psimp__gc_net_build(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels)
{
    const psimp_index *en = g->p->edge_nodes;
    psimp_maxflow *mf = &net->mf;
    psimp_index *cursor = g->list, acc = 0;
    double *tr = g->scratch_cost;
    psimp_result r;
    size_t nv = psimp__gc_net_nodes(g, net, alpha, labels, 1), ne = 0, gi, t;
    r = psimp__gc_net_alloc(g, net, nv);
    if (r != PSIMP_OK) return r;
    net->nv = psimp__gc_net_nodes(g, net, alpha, labels, 0);
    for (gi = 0; gi < nv; ++gi) { /* degrees: every inner edge once, from its lower end */
        psimp_index i = net->var[gi];
        cursor[gi] = 0;
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) {
            psimp_index e = g->adj[t], j = en[2 * e] == i ? en[2 * e + 1] : en[2 * e];
            if (j < i && net->gmap[j] != PSIMP_NONE) { cursor[gi]++; cursor[net->gmap[j]]++; ne++; }
        }
    }
    if (!mf->nodes || nv > mf->node_capacity || 2 * ne > mf->arc_capacity) {
        psimp_maxflow_free(mf);
        r = psimp__mf_init_direct(mf, g->reuse ? nv : g->n, g->reuse ? 2 * ne : 2 * g->m, g->ctx);
        if (r != PSIMP_OK) return r;
    }
    psimp_maxflow_clear(mf);
    if (psimp_maxflow_add_node(mf, nv, NULL) != PSIMP_OK) return PSIMP_ERR_INTERNAL; /* reserved */
    for (gi = 0; gi < nv; ++gi) {
        psimp_index d = cursor[gi], i = net->var[gi];
        mf->nodes[gi].first = acc;
        cursor[gi] = acc;
        acc += d;
        tr[gi] = PSIMP__GC_UNARY_TR(g, net, alpha, labels, i, gi);
        if (g->reuse) net->un0[gi] = tr[gi];
    }
    mf->nodes[nv].first = acc;
    for (gi = 0; gi < nv; ++gi) { /* every edge once: from its lower end when both are inside */
        psimp_index i = net->var[gi];
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) {
            psimp_index e = g->adj[t], u = en[2 * e], v = en[2 * e + 1], j = u == i ? v : u, gj = net->gmap[j], a, b;
            double cu, cv, cap;
            if (j == i || (gj != PSIMP_NONE && j > i)) continue;
            psimp__gc_edge_terms(g, net, alpha, labels, e, &cu, &cv, &cap);
            if (!psimp__isfinite(cu) || !psimp__isfinite(cv) || !psimp__isfinite(cap)) return PSIMP_ERR_NONFINITE;
            if (net->gmap[u] != PSIMP_NONE) tr[net->gmap[u]] += cu;
            if (net->gmap[v] != PSIMP_NONE) tr[net->gmap[v]] += cv;
            if (gj == PSIMP_NONE) continue;
            a = cursor[gj]++; /* the arc lo -> hi: gj is the lower end here */
            b = cursor[gi]++;
            mf->arcs[a].head = (psimp_index)gi;
            mf->arcs[a].sister = b;
            mf->arcs[a].r_cap = cap;
            mf->arcs[b].head = gj;
            mf->arcs[b].sister = a;
            mf->arcs[b].r_cap = 0.0;
            if (g->reuse) net->earc[e] = a;
        }
    }
    for (gi = 0; gi < nv; ++gi) mf->nodes[gi].tr_cap = tr[gi];
    mf->arc_count = 2 * ne;
    mf->compact = 1;
    r = psimp_maxflow_solve(mf, NULL);
    if (r != PSIMP_OK || !g->reuse) return r;
    memcpy(net->labs, labels, g->n * sizeof(psimp_index));
    net->built = 1;
    return PSIMP_OK;
}

/* Applies a new value of a stored term: the difference goes into the residual network. */
#define PSIMP__GC_SET_TR(mf, stored, value, gnode)                                         \
    do { if ((value) != (stored)) { psimp__mf_change_tr((mf), (gnode), (value) - (stored)); (stored) = (value); } } while (0)

/* Brings the solved network of alpha up to the current labelling and solves it again, reusing
 * its flow and search trees (Kohli and Torr): only the terms of nodes whose label changed, and of
 * their edges, are recomputed; their differences go into the residual network. */
static psimp_result psimp__gc_net_update(psimp__gc *g, psimp__gc_net *net, psimp_index alpha, const psimp_index *labels)
{
    const psimp_index *en = g->p->edge_nodes;
    psimp_maxflow *mf = &net->mf;
    size_t i, count = 0, k;
    psimp_result r = PSIMP_OK;
    for (i = 0; i < g->n; ++i) {
        psimp_index gi = net->gmap[i], t;
        if (labels[i] == net->labs[i]) continue;
        g->list[count++] = (psimp_index)i;
        if (gi != PSIMP_NONE) {
            double un = PSIMP__GC_UNARY_TR(g, net, alpha, labels, i, gi);
            PSIMP__GC_SET_TR(mf, net->un0[gi], un, gi);
        }
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) {
            psimp_index e = g->adj[t], u = en[2 * e], v = en[2 * e + 1], j = u == i ? v : u;
            double cu, cv, cap, ou, ov, ocap;
            if (j == i || (j < i && labels[j] != net->labs[j])) continue; /* done from j */
            psimp__gc_edge_terms(g, net, alpha, labels, e, &cu, &cv, &cap);
            psimp__gc_edge_terms(g, net, alpha, net->labs, e, &ou, &ov, &ocap); /* as last set */
            if (!psimp__isfinite(cu) || !psimp__isfinite(cv) || !psimp__isfinite(cap)) { r = PSIMP_ERR_NONFINITE; continue; }
            if (net->gmap[u] != PSIMP_NONE) PSIMP__GC_SET_TR(mf, ou, cu, net->gmap[u]);
            if (net->gmap[v] != PSIMP_NONE) PSIMP__GC_SET_TR(mf, ov, cv, net->gmap[v]);
            if (net->gmap[u] != PSIMP_NONE && net->gmap[v] != PSIMP_NONE && cap != ocap)
                psimp__mf_change_cap(mf, net->earc[e], cap - ocap);
        }
    }
    for (k = 0; k < count; ++k) net->labs[g->list[k]] = labels[g->list[k]];
    if (r == PSIMP_OK && mf->marked_count) psimp__mf_solve_reuse(mf);
    return r;
}

/* Graph node gj is on the sink side of the cut (it can still reach the sink). */
#define PSIMP__GC_SINK(net, gj) ((net)->mf.nodes[gj].parent != PSIMP_NONE && (net)->mf.nodes[gj].is_sink)
/* Node j of the network switches to alpha in the cut. */
#define PSIMP__GC_SWITCHES(net, labels, alpha, j) \
    ((net)->gmap[j] != PSIMP_NONE && (labels)[j] != (alpha) && PSIMP__GC_SINK((net), (net)->gmap[j]))

/* True change of energy if the nodes on the sink side switch to alpha; *out_mag gets the sum of
 * the magnitudes involved (the scale of its rounding error). */
static double psimp__gc_gain(const psimp__gc *g, const psimp__gc_net *net, psimp_index alpha, const psimp_index *labels, double *out_mag)
{
    const psimp_index *en = g->p->edge_nodes;
    double delta = 0.0, mag = 0.0;
    size_t gi, t;
    for (gi = 0; gi < net->nv; ++gi) {
        psimp_index i = net->var[gi];
        if (!PSIMP__GC_SWITCHES(net, labels, alpha, i)) continue;
        delta += net->ac[gi] - g->cur[i];
        mag += fabs(net->ac[gi]) + fabs(g->cur[i]);
        for (t = g->adj_off[i]; t < g->adj_off[i + 1]; ++t) {
            psimp_index e = g->adj[t], j, nl;
            int i_is_u = en[2 * e] == i, js;
            double vn, vo;
            j = i_is_u ? en[2 * e + 1] : en[2 * e];
            if (j == i) continue;
            js = PSIMP__GC_SWITCHES(net, labels, alpha, j);
            if (js && j < i) continue; /* counted from the lower node */
            nl = js ? alpha : labels[j];
            vn = PSIMP__GC_PAIR(g, e, i_is_u, alpha, nl);
            vo = PSIMP__GC_PAIR(g, e, i_is_u, labels[i], labels[j]);
            delta += vn - vo;
            mag += fabs(vn) + fabs(vo);
        }
    }
    *out_mag = mag;
    return delta;
}

/* One expansion move of alpha; *out_tried / *out_accepted tell whether a cut was solved and kept. */
static psimp_result psimp__gc_move(psimp__gc *g, psimp_index alpha, psimp_index *labels, int *out_tried, int *out_accepted)
{
    psimp__gc_net *net = g->reuse ? &g->nets[alpha] : &g->nets[0];
    psimp_result r;
    size_t t;
    double delta, mag;
    *out_tried = *out_accepted = 0;
    r = g->reuse && net->built ? psimp__gc_net_update(g, net, alpha, labels) : psimp__gc_net_build(g, net, alpha, labels);
    if (r == PSIMP_OK && net->nv) {
        *out_tried = 1;
        delta = psimp__gc_gain(g, net, alpha, labels, &mag);
        if (!(delta - delta == 0.0)) r = PSIMP_ERR_NONFINITE;
        else if (delta < -1e-12 * mag) {
            *out_accepted = 1;
            for (t = 0; t < net->nv; ++t) { /* the sides are read before any label changes */
                psimp_index i = net->var[t];
                g->list[t] = (psimp_index)PSIMP__GC_SWITCHES(net, labels, alpha, i);
            }
            for (t = 0; t < net->nv; ++t) {
                if (!g->list[t]) continue;
                labels[net->var[t]] = alpha;
                g->cur[net->var[t]] = net->ac[t];
            }
        }
    }
    if (!g->reuse && net->gmap)
        for (t = 0; t < net->nv; ++t) net->gmap[net->var[t]] = PSIMP_NONE;
    return r;
}

/* Allocates the working state and the label buckets. */
static psimp_result psimp__gc_setup(psimp__gc *g, const psimp_graphcut_problem *p, const psimp_graphcut_options *o)
{
    void *ctx = o->alloc_ctx;
    size_t i, nets;
    double per_label;
    g->p = p;
    g->ctx = ctx;
    g->n = p->node_count;
    g->k = p->label_count;
    g->m = p->edge_count;
    g->missing_allowed = !p->unary_dense && p->unary_missing <= DBL_MAX;
    g->potts = !p->pairwise;
    g->nnz = psimp__gc_count_entries(p);
    if (g->nnz > PSIMP__MF_MAX_NODES) return PSIMP_ERR_TOO_LARGE;
    /* one network per label when they fit (about 68 bytes per node and 36 per edge each) */
    per_label = 68.0 * (double)g->n + 36.0 * (double)g->m;
    g->reuse = o->reuse_networks > 0 || (o->reuse_networks == 0 && per_label * (double)g->k <= 268435456.0);
    nets = g->reuse ? g->k : 1;
    g->adj_off = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n + 1, sizeof(psimp_index)));
    g->adj = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, 2 * g->m, sizeof(psimp_index)));
    g->lab_off = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->k + 1, sizeof(psimp_index)));
    g->lab_node = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->nnz, sizeof(psimp_index)));
    g->lab_cost = PSIMP__CAST(double *, psimp__alloc_array(ctx, g->nnz, sizeof(double)));
    g->cur = PSIMP__CAST(double *, psimp__alloc_array(ctx, g->n, sizeof(double)));
    g->scratch_cost = PSIMP__CAST(double *, psimp__alloc_array(ctx, g->n, sizeof(double)));
    g->list = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n, sizeof(psimp_index)));
    g->init = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n, sizeof(psimp_index)));
    g->start = PSIMP__CAST(psimp_index *, psimp__alloc_array(ctx, g->n, sizeof(psimp_index)));
    g->last_try = PSIMP__CAST(size_t *, psimp__alloc_array(ctx, g->k, sizeof(size_t)));
    g->nets = PSIMP__CAST(psimp__gc_net *, psimp__calloc_array(ctx, nets, sizeof(psimp__gc_net)));
    if (g->nets) g->net_count = nets;
    if (!g->adj_off || (g->m && !g->adj) || !g->lab_off || (g->nnz && (!g->lab_node || !g->lab_cost)) ||
        !g->cur || !g->scratch_cost || !g->list || !g->init || !g->start || !g->last_try || !g->nets)
        return PSIMP_ERR_OUT_OF_MEMORY;
    for (i = 0; i < nets; ++i) g->nets[i].mf.alloc_ctx = ctx;
    psimp__gc_build_adjacency(g);
    for (i = 0; i < g->k; ++i) g->last_try[i] = (size_t)-1;
    return psimp__gc_build_buckets(g);
}

/* Replaces PSIMP_NONE labels by the cheapest (when `forbidden` is 0) or forbidden ones (when 1);
 * fills g->cur. Returns PSIMP_ERR_INVALID_ARGUMENT for a node with no allowed label. */
static psimp_result psimp__gc_fix_labels(psimp__gc *g, psimp_index *labels, int forbidden)
{
    const psimp_graphcut_problem *p = g->p;
    psimp_index *mark = NULL;
    size_t i, longest = 0;
    psimp_result r = PSIMP_OK;
    if (g->missing_allowed) {
        for (i = 0; i < g->n; ++i)
            if (p->unary_offsets[i + 1] - p->unary_offsets[i] > longest) longest = p->unary_offsets[i + 1] - p->unary_offsets[i];
        mark = PSIMP__CAST(psimp_index *, psimp__calloc_array(g->ctx, longest + 1, sizeof(psimp_index)));
        if (!mark) return PSIMP_ERR_OUT_OF_MEMORY;
    }
    for (i = 0; i < g->n && r == PSIMP_OK; ++i) {
        double c = labels[i] == PSIMP_NONE ? HUGE_VAL : psimp__gc_unary(p, i, labels[i]);
        if (labels[i] == PSIMP_NONE || (forbidden && !(c <= DBL_MAX))) {
            labels[i] = psimp__gc_cheapest(g, i, mark);
            if (labels[i] == PSIMP_NONE) r = PSIMP_ERR_INVALID_ARGUMENT;
            else c = psimp__gc_unary(p, i, labels[i]);
        }
        g->cur[i] = c;
    }
    psimp__free(g->ctx, mark, (longest + 1) * sizeof(psimp_index));
    return r;
}

/* Cycles over the labels until a cycle changes nothing. */
static psimp_result psimp__gc_cycles(psimp__gc *g, const psimp_graphcut_options *o, psimp_index *labels, psimp_graphcut_stats *st)
{
    int cycle, max_cycles = o->max_cycles > 0 ? o->max_cycles : 100, tried, accepted, changed;
    size_t version = 0, alpha;
    double scale = 1.0;
    psimp_result r;
    for (cycle = 0; cycle < max_cycles; ++cycle) {
        st->cycles = cycle + 1;
        changed = 0;
        for (alpha = 0; alpha < g->k; ++alpha) {
            if (g->last_try[alpha] == version) continue; /* nothing changed since: same result */
            if (!g->missing_allowed && g->lab_off[alpha] == g->lab_off[alpha + 1]) continue;
            if (o->progress && o->progress(o->progress_user, "graphcut", 1.0 - scale * (1.0 - 0.5 * (double)alpha / (double)g->k)))
                return PSIMP_ERR_CANCELLED;
            r = psimp__gc_move(g, (psimp_index)alpha, labels, &tried, &accepted);
            if (r != PSIMP_OK) return r;
            st->moves_tried += (size_t)tried;
            st->moves_accepted += (size_t)accepted;
            version += (size_t)accepted;
            changed |= accepted;
            g->last_try[alpha] = version;
        }
        scale *= 0.5;
        if (!changed) { st->converged = 1; break; }
    }
    if (o->progress && o->progress(o->progress_user, "graphcut", 1.0)) return PSIMP_ERR_CANCELLED;
    return PSIMP_OK;
}

PSIMP_API psimp_result psimp_graphcut_expand_stats(const psimp_graphcut_problem *problem, const psimp_graphcut_options *opt,
                                                   psimp_index *labels, double *out_energy_before,
                                                   double *out_energy_after, psimp_graphcut_stats *out_stats)
{
    psimp_graphcut_options o = opt ? *opt : psimp_graphcut_options_default();
    psimp_graphcut_stats st;
    psimp__gc g;
    psimp_result r;
    double before = 0.0, after = 0.0;
    int have_init = 0;
    memset(&g, 0, sizeof(g));
    memset(&st, 0, sizeof(st));
    r = psimp__gc_validate(problem, labels);
    if (r == PSIMP_OK && problem->node_count == 0) st.converged = 1;
    if (r != PSIMP_OK || problem->node_count == 0) goto done;
    r = psimp__gc_setup(&g, problem, &o);
    if (r != PSIMP_OK) goto done;
    memcpy(g.init, labels, g.n * sizeof(psimp_index));
    have_init = 1;
    r = psimp__gc_fix_labels(&g, labels, 0);
    if (r != PSIMP_OK) goto done;
    before = psimp_graphcut_energy(problem, labels);
    if (before != before) { r = PSIMP_ERR_NONFINITE; goto done; }
    memcpy(g.start, labels, g.n * sizeof(psimp_index));
    r = psimp__gc_fix_labels(&g, labels, 1);
    if (r == PSIMP_OK) r = psimp__gc_cycles(&g, &o, labels, &st);
    if (r != PSIMP_OK) goto done;
    after = psimp_graphcut_energy(problem, labels);
    if (!psimp__isfinite(after)) { r = PSIMP_ERR_NONFINITE; goto done; } /* unaries are finite now */
    if (after > before) { /* only rounding can get here: keep the start */
        memcpy(labels, g.start, g.n * sizeof(psimp_index));
        after = before;
    }
done:
    if (r != PSIMP_OK) {
        if (have_init) memcpy(labels, g.init, g.n * sizeof(psimp_index));
        before = after = 0.0;
        memset(&st, 0, sizeof(st));
    }
    if (out_energy_before) *out_energy_before = before;
    if (out_energy_after) *out_energy_after = after;
    if (out_stats) *out_stats = st;
    psimp__gc_free(&g);
    return r;
}

PSIMP_API psimp_result psimp_graphcut_expand(const psimp_graphcut_problem *problem, const psimp_graphcut_options *opt,
                                             psimp_index *labels, double *out_energy_before, double *out_energy_after)
{
    return psimp_graphcut_expand_stats(problem, opt, labels, out_energy_before, out_energy_after, NULL);
}

/* ---- text format ---- */
typedef struct psimp__gct {
    const char *s;
    size_t size, pos, line; /* line: 1-based number of the current line */
    const char *lb;         /* current line and its length (without the newline) */
    size_t ll, tp;          /* tp: position of the next token in the line */
} psimp__gct;

static int psimp__gct_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/* Moves to the next line that is neither blank nor a comment; 0 at the end of the text. */
static int psimp__gct_next_line(psimp__gct *r)
{
    while (r->pos < r->size) {
        size_t b = r->pos, e = b, k;
        while (e < r->size && r->s[e] != '\n') ++e;
        r->pos = e < r->size ? e + 1 : e;
        r->line++;
        for (k = b; k < e && psimp__gct_space(r->s[k]); ++k) {}
        if (k == e || r->s[k] == '#') continue;
        r->lb = r->s + b;
        r->ll = e - b;
        r->tp = 0;
        return 1;
    }
    return 0;
}

/* Next whitespace-separated token of the current line; 0 when there is none. */
static int psimp__gct_token(psimp__gct *r, const char **tok, size_t *len)
{
    size_t b;
    while (r->tp < r->ll && psimp__gct_space(r->lb[r->tp])) r->tp++;
    if (r->tp >= r->ll) return 0;
    b = r->tp;
    while (r->tp < r->ll && !psimp__gct_space(r->lb[r->tp])) r->tp++;
    *tok = r->lb + b;
    *len = r->tp - b;
    return 1;
}

static int psimp__gct_uint(psimp__gct *r, size_t max, size_t *out)
{
    const char *t;
    size_t len, i, v = 0;
    if (!psimp__gct_token(r, &t, &len)) return 0;
    for (i = 0; i < len; ++i) {
        if (t[i] < '0' || t[i] > '9') return 0;
        v = v * 10 + (size_t)(t[i] - '0');
        if (v > max) return 0;
    }
    *out = v;
    return 1;
}

/* 1: a number (possibly infinite), 0: not a number, -1: NaN. */
static int psimp__gct_double(psimp__gct *r, double *out)
{
    const char *t;
    char buf[64], *end;
    size_t len;
    if (!psimp__gct_token(r, &t, &len) || len >= sizeof(buf)) return 0;
    memcpy(buf, t, len);
    buf[len] = '\0';
    *out = strtod(buf, &end);
    if (end != buf + len) return 0;
    return *out == *out ? 1 : -1;
}

static int psimp__gct_word(psimp__gct *r, const char *w)
{
    const char *t;
    size_t len;
    return psimp__gct_token(r, &t, &len) && len == strlen(w) && memcmp(t, w, len) == 0;
}

/* Reads `nodes N labels K edges E` and checks that the rest of the text can hold the numbers. */
static psimp_result psimp__gct_header(psimp__gct *r, size_t *n, size_t *k, size_t *m, psimp_diag *diag)
{
    const char *t;
    size_t len, count, e3;
    if (!psimp__gct_next_line(r)) { psimp__diag_set(diag, r->line, r->pos, "missing the line 'nodes N labels K edges E'"); return PSIMP_ERR_PARSE; }
    if (!psimp__gct_word(r, "nodes") || !psimp__gct_uint(r, PSIMP__MF_MAX_NODES, n) ||
        !psimp__gct_word(r, "labels") || !psimp__gct_uint(r, PSIMP__MF_MAX_NODES, k) ||
        !psimp__gct_word(r, "edges") || !psimp__gct_uint(r, PSIMP__MF_MAX_ARCS / 2 - 1, m) ||
        psimp__gct_token(r, &t, &len)) {
        psimp__diag_set(diag, r->line, r->pos, "expected 'nodes N labels K edges E' (non-negative integers)");
        return PSIMP_ERR_PARSE;
    }
    if (*n > 0 && *k == 0) { psimp__diag_set(diag, r->line, r->pos, "labels must be positive when there are nodes"); return PSIMP_ERR_PARSE; }
    if (*n == 0 && *m > 0) { psimp__diag_set(diag, r->line, r->pos, "edges given but no nodes"); return PSIMP_ERR_PARSE; }
    /* every number takes at least a character and a separator */
    if (!psimp__size_mul(*n, *k, &count) || !psimp__size_mul(*m, 3, &e3) || !psimp__size_add(count, e3, &count) ||
        count > (r->size - r->pos) / 2 + 1) {
        psimp__diag_set(diag, r->line, r->pos, "the file is too short for the costs and edges its header announces");
        return PSIMP_ERR_PARSE;
    }
    return PSIMP_OK;
}

static psimp_result psimp__gct_body(psimp__gct *r, psimp_graphcut_text *out, psimp_diag *diag)
{
    size_t n = out->problem.node_count, k = out->problem.label_count, m = out->problem.edge_count, i, j, u, v;
    const char *t;
    size_t len;
    int ok;
    for (i = 0; i < n; ++i) {
        if (!psimp__gct_next_line(r)) { psimp__diag_set(diag, r->line, r->pos, "end of file: fewer node lines than 'nodes N'"); return PSIMP_ERR_PARSE; }
        for (j = 0; j < k; ++j) {
            ok = psimp__gct_double(r, &out->unary[i * k + j]);
            if (ok == 0) { psimp__diag_set(diag, r->line, r->pos, "expected K numbers (unary costs) on a node line"); return PSIMP_ERR_PARSE; }
            if (ok < 0 || out->unary[i * k + j] < -DBL_MAX) { psimp__diag_set(diag, r->line, r->pos, "unary cost is NaN or -inf"); return PSIMP_ERR_NONFINITE; }
        }
        if (psimp__gct_token(r, &t, &len)) { psimp__diag_set(diag, r->line, r->pos, "more than K numbers on a node line"); return PSIMP_ERR_PARSE; }
    }
    for (i = 0; i < m; ++i) {
        if (!psimp__gct_next_line(r)) { psimp__diag_set(diag, r->line, r->pos, "end of file: fewer edge lines than 'edges E'"); return PSIMP_ERR_PARSE; }
        if (!psimp__gct_uint(r, (size_t)PSIMP_NONE, &u) || !psimp__gct_uint(r, (size_t)PSIMP_NONE, &v)) {
            psimp__diag_set(diag, r->line, r->pos, "expected 'u v w' with node indices u, v");
            return PSIMP_ERR_PARSE;
        }
        if (u >= n || v >= n) { psimp__diag_set(diag, r->line, r->pos, "edge node index out of range (0-based)"); return PSIMP_ERR_PARSE; }
        ok = psimp__gct_double(r, &out->edge_weights[i]);
        if (ok == 0 || psimp__gct_token(r, &t, &len)) { psimp__diag_set(diag, r->line, r->pos, "expected 'u v w' with a number w"); return PSIMP_ERR_PARSE; }
        if (ok < 0 || !psimp__isfinite(out->edge_weights[i])) { psimp__diag_set(diag, r->line, r->pos, "edge weight is not finite"); return PSIMP_ERR_NONFINITE; }
        out->edge_nodes[2 * i] = (psimp_index)u;
        out->edge_nodes[2 * i + 1] = (psimp_index)v;
    }
    if (psimp__gct_next_line(r)) { psimp__diag_set(diag, r->line, r->pos, "unexpected data after the last edge line"); return PSIMP_ERR_PARSE; }
    return PSIMP_OK;
}

PSIMP_API void psimp_graphcut_text_free(psimp_graphcut_text *t)
{
    void *ctx;
    if (!t) return;
    ctx = t->alloc_ctx;
    psimp__free(ctx, t->unary, t->problem.node_count * t->problem.label_count * sizeof(double));
    psimp__free(ctx, t->edge_nodes, 2 * t->problem.edge_count * sizeof(psimp_index));
    psimp__free(ctx, t->edge_weights, t->problem.edge_count * sizeof(double));
    memset(t, 0, sizeof(*t));
    t->alloc_ctx = ctx;
}

PSIMP_API psimp_result psimp_graphcut_parse_text(const char *text, size_t size, void *alloc_ctx,
                                                 psimp_graphcut_text *out, psimp_diag *diag)
{
    psimp__gct r;
    psimp_result res;
    size_t n = 0, k = 0, m = 0;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = alloc_ctx;
    if (diag) memset(diag, 0, sizeof(*diag));
    if (!text && size) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(&r, 0, sizeof(r));
    r.s = text;
    r.size = size;
    res = psimp__gct_header(&r, &n, &k, &m, diag);
    if (res != PSIMP_OK) return res;
    out->problem.node_count = n;
    out->problem.label_count = k;
    out->problem.edge_count = m;
    out->problem.unary_missing = HUGE_VAL;
    out->unary = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, n * k, sizeof(double)));
    out->edge_nodes = PSIMP__CAST(psimp_index *, psimp__alloc_array(alloc_ctx, 2 * m, sizeof(psimp_index)));
    out->edge_weights = PSIMP__CAST(double *, psimp__alloc_array(alloc_ctx, m, sizeof(double)));
    if ((n && k && !out->unary) || (m && (!out->edge_nodes || !out->edge_weights))) res = PSIMP_ERR_OUT_OF_MEMORY;
    if (res == PSIMP_OK) res = psimp__gct_body(&r, out, diag);
    if (res != PSIMP_OK) { psimp_graphcut_text_free(out); return res; }
    out->problem.unary_dense = out->unary;
    out->problem.edge_nodes = out->edge_nodes;
    out->problem.edge_weights = out->edge_weights;
    return PSIMP_OK;
}
