/* =========================================================================
 * >>graphcut   Max-flow and alpha-expansion (paper section 7, [BVZ01])      [api]
 * ========================================================================= */
/* A Boykov-Kolmogorov max-flow / min-cut solver (augmenting paths on two search trees that are
 * kept between augmentations; iterative, no recursion) with double capacities, usable alone, and
 * alpha-expansion [Boykov, Veksler, Zabih 2001] over it for pairwise costs that depend on both
 * labels (a metric, not only Potts), with sparse unaries so that thousands of labels work.
 * Each expansion move uses the Kolmogorov-Zabih construction of the four values V(a,a) = 0,
 * V(a,lv), V(lu,a), V(lu,lv); a term that is not regular (the metric's triangle inequality fails)
 * is truncated for that move, and every move is kept only if the true energy decreases, so the
 * energy never increases. Deterministic: same input, same labels, bit for bit. */

/* ---- max-flow ---- */
struct psimp__maxflow_node;
struct psimp__maxflow_arc;
/* A flow network: nodes 0..node_count-1 plus the source s and the sink t.
 * Zero it or psimp_maxflow_init it; free with psimp_maxflow_free. Fields are read-only. */
typedef struct psimp_maxflow {
    size_t node_count, node_capacity;
    size_t arc_count, arc_capacity;      /* arcs come in pairs: 2 per edge */
    struct psimp__maxflow_node *nodes;   /* private */
    struct psimp__maxflow_arc *arcs;     /* private */
    struct psimp__maxflow_arc *arcs_scratch; /* private: the other buffer of the arc sort */
    psimp_index *arc_pos;                /* private scratch, arc_capacity */
    psimp_index *orphans;                /* private scratch, node_capacity */
    psimp_index *marked;                 /* private: nodes changed since the last solve */
    size_t marked_count;                 /* private */
    psimp_index time;                    /* private: clock of the search-tree heuristics */
    int compact;                         /* private: arcs sorted by tail since the last edge */
    double flow;                         /* the value of the last solve (includes constants) */
    int solved;                          /* 1 after psimp_maxflow_solve until the next change */
    void *alloc_ctx;
} psimp_maxflow;

/* Prepares an empty network with room for node_hint nodes and edge_hint edges (both may be 0;
 * the arrays grow as needed). Returns PSIMP_OK or PSIMP_ERR_OUT_OF_MEMORY / _TOO_LARGE with
 * *mf zeroed. alloc_ctx is passed to the allocation hooks. */
PSIMP_API psimp_result psimp_maxflow_init(psimp_maxflow *mf, size_t node_hint, size_t edge_hint,
                                          void *alloc_ctx);
/* Adds `count` nodes with no terminal capacity; *out_first (may be NULL) gets the first index.
 * At most 2^32 - 4 nodes. Returns PSIMP_OK, _OUT_OF_MEMORY or _TOO_LARGE. */
PSIMP_API psimp_result psimp_maxflow_add_node(psimp_maxflow *mf, size_t count, psimp_index *out_first);
/* Adds the edge u -> v of capacity cap and v -> u of capacity rev_cap (both finite, >= 0).
 * u == v is ignored. Returns PSIMP_OK, _INVALID_ARGUMENT (index or negative capacity),
 * _NONFINITE, _OUT_OF_MEMORY or _TOO_LARGE (at most 2^31 - 2 edges). */
PSIMP_API psimp_result psimp_maxflow_add_edge(psimp_maxflow *mf, psimp_index u, psimp_index v,
                                              double cap, double rev_cap);
/* Adds capacity s -> u (cap_source, paid when u ends on the sink side) and u -> t (cap_sink,
 * paid when u ends on the source side). Calls accumulate. Either may be negative: only their
 * difference goes into the network, and min(cap_source, cap_sink) is added to the flow as a
 * constant, so solve minimizes the cut cost of the energy these terms describe.
 * Returns PSIMP_OK, _INVALID_ARGUMENT (index) or _NONFINITE. */
PSIMP_API psimp_result psimp_maxflow_add_tweights(psimp_maxflow *mf, psimp_index u,
                                                  double cap_source, double cap_sink);
/* Computes a maximum flow, hence a minimum s-t cut. *out_flow (may be NULL) gets its value,
 * constants of add_tweights included. Deterministic; allocates nothing. Returns PSIMP_OK or
 * _INVALID_ARGUMENT. The network may be extended afterwards (nodes, edges, terminal weights)
 * and solved again: the flow found so far is kept and the new value is the new maximum. */
PSIMP_API psimp_result psimp_maxflow_solve(psimp_maxflow *mf, double *out_flow);
/* After solve: 1 when node u is on the source side of the minimum cut, else 0. Nodes that
 * either side would fit go to the source side (the sink side is the set of nodes that can still
 * reach t in the residual network). */
PSIMP_API int psimp_maxflow_is_source_side(const psimp_maxflow *mf, psimp_index u);
/* Removes every node and edge, keeping the memory for the next network. */
PSIMP_API void psimp_maxflow_clear(psimp_maxflow *mf);
/* Frees the network; accepts a zeroed object, can be called twice. */
PSIMP_API void psimp_maxflow_free(psimp_maxflow *mf);

/* ---- alpha-expansion ---- */
/* Full cost of edge `edge` when its two nodes take these labels (label_u for edge_nodes[2e],
 * label_v for edge_nodes[2e + 1]). Must be finite and 0 when label_u == label_v (the solver
 * never asks for equal labels). For the expansion guarantee it should be a metric. */
typedef double (*psimp_pairwise_fn)(void *user, psimp_index edge, psimp_index label_u, psimp_index label_v);

/* A labelling problem: E(L) = sum_i D_i(L_i) + sum_e V_e(L_u, L_v). */
typedef struct psimp_graphcut_problem {
    size_t node_count, label_count, edge_count;
    const double *unary_dense;        /* node_count * label_count row-major, or NULL to use the sparse form */
    const psimp_index *unary_offsets; /* sparse form: node_count + 1 offsets into unary_labels/unary_costs */
    const psimp_index *unary_labels;  /* candidate labels of each node (any order, no repeats) */
    const double *unary_costs;
    double unary_missing;             /* cost of a label absent from a node's sparse list; INFINITY (HUGE_VAL) forbids it */
    const psimp_index *edge_nodes;    /* 2 * edge_count node pairs */
    const double *edge_weights;       /* Potts weight per edge (paid when labels differ) when pairwise == NULL; may be NULL then all 1 */
    psimp_pairwise_fn pairwise;       /* NULL = Potts with edge_weights */
    void *pairwise_user;
} psimp_graphcut_problem;

typedef struct psimp_graphcut_options {
    int max_cycles;             /* cycles over all labels; 0 = default 100 */
    void *alloc_ctx;            /* passed to POLYSIMP_MALLOC/REALLOC/FREE */
    psimp_progress_fn progress; /* may be NULL; stage "graphcut"; return non-zero to cancel */
    void *progress_user;
    int reuse_networks;         /* 0 = default: keep one max-flow network per label and update it
                                   between moves (flow and search trees reused) when all fit in
                                   256 MiB (about 68 bytes per node + 36 per edge, per label);
                                   1 = always; -1 = never (rebuild every move, least memory) */
} psimp_graphcut_options;
/* What a run did (psimp_graphcut_expand_stats). */
typedef struct psimp_graphcut_stats {
    int cycles;                 /* cycles over the labels that were started */
    size_t moves_tried;         /* max-flow problems solved */
    size_t moves_accepted;      /* moves that lowered the energy */
    int converged;              /* 1 when the last cycle changed nothing (0: max_cycles reached) */
} psimp_graphcut_stats;
/* Defaults: max_cycles 100, no progress, default allocator. */
PSIMP_API psimp_graphcut_options psimp_graphcut_options_default(void);

/* Energy of a labelling: sum of unaries plus pairwise terms. INFINITY when a node has a
 * forbidden label; NaN when the problem or a label is invalid (no other validation). */
PSIMP_API double psimp_graphcut_energy(const psimp_graphcut_problem *problem, const psimp_index *labels);

/* Alpha-expansion until no expansion lowers the energy, or max_cycles cycles.
 * labels: in: the initial labelling, or all PSIMP_NONE to start from each node's cheapest label
 * (ties to the lowest); a PSIMP_NONE entry or a forbidden initial label is replaced by the
 * node's cheapest label. out: the result. Labels where unary is INFINITY are never chosen.
 * Each move is an exact minimum cut (Kolmogorov-Zabih construction, ties to "keep") over the
 * nodes that may take alpha; a label no node can take is skipped, and so is a label tried since
 * the labelling last changed. A pairwise term that is not regular for a move (the triangle
 * inequality V(a,c) <= V(a,b) + V(b,c) fails) is truncated for that move: V(l_u,l_v) is taken
 * as V(l_u,alpha) + V(alpha,l_v), so the move is then only approximately best; with a metric
 * (Potts, |h(a) - h(b)| w) every move is optimal and the BVZ bound E <= 2c E* holds.
 * out_energy_before / out_energy_after (may be NULL): energy of the given labelling and of the
 * result; after <= before always. opt may be NULL (defaults). Reaching max_cycles is not an
 * error (the labelling is still the best found).
 * Returns PSIMP_OK; _INVALID_ARGUMENT (bad index, a label out of range, a repeated sparse
 * label, a node with no allowed label); _NONFINITE (NaN or -INFINITY cost, a non-finite edge
 * weight or pairwise value); _OUT_OF_MEMORY; _TOO_LARGE; _CANCELLED. On error `labels` is left
 * as given and the energies are 0. Memory: O(nodes + edges + sparse entries + labels), times
 * the label count when networks are kept (options.reuse_networks). */
PSIMP_API psimp_result psimp_graphcut_expand(const psimp_graphcut_problem *problem,
                                             const psimp_graphcut_options *opt, psimp_index *labels,
                                             double *out_energy_before, double *out_energy_after);
/* psimp_graphcut_expand, also reporting what it did in *out_stats (may be NULL; zeroed on error). */
PSIMP_API psimp_result psimp_graphcut_expand_stats(const psimp_graphcut_problem *problem,
                                                   const psimp_graphcut_options *opt, psimp_index *labels,
                                                   double *out_energy_before, double *out_energy_after,
                                                   psimp_graphcut_stats *out_stats);

/* ---- text format of `polysimp graphcut` ---- */
/* A problem read from text: '#' comment lines and blank lines anywhere, then a line
 * `nodes N labels K edges E`, N lines of K unary costs ("inf" forbids a label), E lines `u v w`
 * (0-based nodes, Potts weight w paid when the two labels differ). Free with
 * psimp_graphcut_text_free; `problem` points into the object's arrays. */
typedef struct psimp_graphcut_text {
    psimp_graphcut_problem problem;
    double *unary;         /* node_count * label_count */
    psimp_index *edge_nodes;
    double *edge_weights;
    void *alloc_ctx;
} psimp_graphcut_text;
/* Parses `size` bytes of text (need not be NUL-terminated). Checks every count against the text
 * size before allocating. Returns PSIMP_OK, _PARSE (diag gets the 1-based line and a message),
 * _NONFINITE (NaN, -inf, infinite weight), _OUT_OF_MEMORY or _TOO_LARGE; `out` zeroed on error.
 * diag and alloc_ctx may be NULL. */
PSIMP_API psimp_result psimp_graphcut_parse_text(const char *text, size_t size, void *alloc_ctx,
                                                 psimp_graphcut_text *out, psimp_diag *diag);
PSIMP_API void psimp_graphcut_text_free(psimp_graphcut_text *t);
