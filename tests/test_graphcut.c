/* tests/test_graphcut.c - max-flow against brute force and Edmonds-Karp, expansion moves against
 * brute force, alpha-expansion bounds, sparse labels, the text parser, failures. */
#include "test.h"
#include <stdint.h>
/* The huge-page hint, recorded: test_arena checks where the expansion's block goes, and fills
 * the hinted range with garbage (the block is uninitialised memory; nothing may rely on zeros). */
static long hint_calls, hint_misaligned;
static void hint_large(void *p, size_t bytes)
{
    hint_calls++;
    if ((uintptr_t)p % ((size_t)2 << 20) != 0 || bytes % ((size_t)2 << 20) != 0) hint_misaligned++;
    memset(p, 0xA5, bytes);
}
#define POLYSIMP_ADVISE_LARGE(ptr, bytes) hint_large((ptr), (bytes))
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"

/* ---------- max-flow ---------- */

typedef struct mf_case {
    int n, m;
    int eu[64], ev[64];
    double cap[64], rev[64];
    double cs[12], ct[12]; /* accumulated terminal costs: cs paid on the sink side, ct on the source side */
} mf_case;

static double rnd_cap(int integer)
{
    double x = test_uniform();
    if (x < 0.2) return 0.0;
    return integer ? (double)(int)(test_uniform() * 10.0) : test_range(0.0, 5.0);
}

static double mf_cut_cost(const mf_case *c, unsigned sinkmask)
{
    double e = 0.0;
    int i;
    for (i = 0; i < c->n; ++i) e += (sinkmask >> i & 1u) ? c->cs[i] : c->ct[i];
    for (i = 0; i < c->m; ++i) {
        int su = !(sinkmask >> c->eu[i] & 1u), sv = !(sinkmask >> c->ev[i] & 1u);
        if (su && !sv) e += c->cap[i];
        if (sv && !su) e += c->rev[i];
    }
    return e;
}

static void mf_case_random(mf_case *c, int integer)
{
    int i;
    c->n = 1 + (int)(test_uniform() * 12.0);
    c->m = (int)(test_uniform() * 40.0);
    for (i = 0; i < c->n; ++i) { c->cs[i] = 0.0; c->ct[i] = 0.0; }
    for (i = 0; i < c->m; ++i) {
        c->eu[i] = (int)(test_uniform() * c->n);
        c->ev[i] = (int)(test_uniform() * c->n);
        if (c->eu[i] == c->ev[i]) { c->cap[i] = c->rev[i] = 0.0; continue; }
        c->cap[i] = rnd_cap(integer);
        c->rev[i] = rnd_cap(integer);
    }
}

static void test_maxflow_bruteforce(void)
{
    int trial;
    test_seed(11);
    for (trial = 0; trial < 600; ++trial) {
        mf_case c;
        psimp_maxflow mf;
        double flow = -1.0, best = HUGE_VAL, got;
        unsigned s, mask = 0;
        int i, integer = trial & 1;
        mf_case_random(&c, integer);
        CHECK(psimp_maxflow_init(&mf, trial % 3 ? (size_t)c.n : 0, trial % 3 ? (size_t)c.m : 0, NULL) == PSIMP_OK);
        CHECK(psimp_maxflow_add_node(&mf, (size_t)c.n, NULL) == PSIMP_OK);
        for (i = 0; i < c.m; ++i)
            CHECK(psimp_maxflow_add_edge(&mf, (psimp_index)c.eu[i], (psimp_index)c.ev[i], c.cap[i], c.rev[i]) == PSIMP_OK);
        for (i = 0; i < 2 * c.n; ++i) { /* two calls per node on average, some negative */
            int u = (int)(test_uniform() * c.n);
            double a = rnd_cap(integer), b = rnd_cap(integer);
            if (test_uniform() < 0.2) a = -a;
            CHECK(psimp_maxflow_add_tweights(&mf, (psimp_index)u, a, b) == PSIMP_OK);
            c.cs[u] += a;
            c.ct[u] += b;
        }
        CHECK(psimp_maxflow_solve(&mf, &flow) == PSIMP_OK);
        for (s = 0; s < (1u << c.n); ++s) {
            double e = mf_cut_cost(&c, s);
            if (e < best) best = e;
        }
        for (i = 0; i < c.n; ++i) if (!psimp_maxflow_is_source_side(&mf, (psimp_index)i)) mask |= 1u << i;
        got = mf_cut_cost(&c, mask);
        CHECKM(fabs(flow - best) <= 1e-9 * (1.0 + fabs(best)), "trial %d: flow %.17g, brute force %.17g", trial, flow, best);
        CHECKM(fabs(got - best) <= 1e-9 * (1.0 + fabs(best)), "trial %d: cut %.17g, brute force %.17g", trial, got, best);
        /* extend the solved network and solve again: the flow found so far is kept */
        if (c.n >= 2 && c.m < 60) {
            c.eu[c.m] = 0; c.ev[c.m] = c.n - 1; c.cap[c.m] = 3.0; c.rev[c.m] = 1.0;
            CHECK(psimp_maxflow_add_edge(&mf, 0, (psimp_index)(c.n - 1), 3.0, 1.0) == PSIMP_OK);
            c.m++;
            CHECK(psimp_maxflow_add_tweights(&mf, 1, 2.0, 0.5) == PSIMP_OK);
            c.cs[1] += 2.0; c.ct[1] += 0.5;
            CHECK(psimp_maxflow_solve(&mf, &flow) == PSIMP_OK);
            best = HUGE_VAL;
            for (s = 0; s < (1u << c.n); ++s) { double e = mf_cut_cost(&c, s); if (e < best) best = e; }
            CHECKM(fabs(flow - best) <= 1e-9 * (1.0 + fabs(best)), "trial %d re-solve: flow %.17g, brute force %.17g", trial, flow, best);
        }
        psimp_maxflow_free(&mf);
        psimp_maxflow_free(&mf); /* twice is fine */
    }
}

/* Edmonds-Karp on a dense matrix: an independent check on graphs too big for brute force. */
#define EK_N 152
static double ek_cap[EK_N][EK_N];
static double edmonds_karp(int n, int s, int t)
{
    static int prev[EK_N], queue[EK_N];
    double flow = 0.0;
    for (;;) {
        int head = 0, tail = 0, i, v;
        double b = HUGE_VAL;
        for (i = 0; i < n; ++i) prev[i] = -1;
        prev[s] = s;
        queue[tail++] = s;
        while (head < tail && prev[t] < 0) {
            int u = queue[head++];
            for (v = 0; v < n; ++v)
                if (prev[v] < 0 && ek_cap[u][v] > 1e-12) { prev[v] = u; queue[tail++] = v; }
        }
        if (prev[t] < 0) return flow;
        for (v = t; v != s; v = prev[v]) if (ek_cap[prev[v]][v] < b) b = ek_cap[prev[v]][v];
        for (v = t; v != s; v = prev[v]) { ek_cap[prev[v]][v] -= b; ek_cap[v][prev[v]] += b; }
        flow += b;
    }
}

static void test_maxflow_edmonds_karp(void)
{
    int trial;
    test_seed(12);
    for (trial = 0; trial < 30; ++trial) {
        int n = 50 + (int)(test_uniform() * 100.0), s = n, t = n + 1, i, j, m;
        psimp_maxflow mf;
        double flow, ek;
        memset(ek_cap, 0, sizeof(ek_cap));
        CHECK(psimp_maxflow_init(&mf, 0, 0, NULL) == PSIMP_OK);
        CHECK(psimp_maxflow_add_node(&mf, (size_t)n, NULL) == PSIMP_OK);
        m = n * 4;
        for (i = 0; i < m; ++i) {
            int u = (int)(test_uniform() * n), v = (trial & 1) ? (u + 1 + (int)(test_uniform() * 5.0)) % n : (int)(test_uniform() * n);
            double a = test_range(0.0, 3.0), b = test_uniform() < 0.5 ? 0.0 : test_range(0.0, 3.0);
            if (u == v) continue;
            CHECK(psimp_maxflow_add_edge(&mf, (psimp_index)u, (psimp_index)v, a, b) == PSIMP_OK);
            ek_cap[u][v] += a;
            ek_cap[v][u] += b;
        }
        for (j = 0; j < n; ++j) {
            double a = test_uniform() < 0.3 ? test_range(0.0, 4.0) : 0.0;
            double b = test_uniform() < 0.3 ? test_range(0.0, 4.0) : 0.0;
            CHECK(psimp_maxflow_add_tweights(&mf, (psimp_index)j, a, b) == PSIMP_OK);
            ek_cap[s][j] += a;
            ek_cap[j][t] += b;
        }
        CHECK(psimp_maxflow_solve(&mf, &flow) == PSIMP_OK);
        ek = edmonds_karp(n + 2, s, t);
        CHECKM(fabs(flow - ek) <= 1e-8 * (1.0 + ek), "trial %d: BK %.17g, Edmonds-Karp %.17g", trial, flow, ek);
        psimp_maxflow_free(&mf);
    }
}

/* The private incremental path: change capacities of a solved network, solve again reusing the
 * flow and the search trees, compare with brute force on the changed network. */
static void test_maxflow_incremental(void)
{
    int trial;
    test_seed(13);
    for (trial = 0; trial < 400; ++trial) {
        mf_case c;
        psimp_maxflow mf;
        psimp_index arc_of[64];
        double best, tr[12];
        unsigned s, mask;
        int i, round;
        mf_case_random(&c, trial & 1);
        CHECK(psimp_maxflow_init(&mf, (size_t)c.n, (size_t)c.m, NULL) == PSIMP_OK);
        CHECK(psimp_maxflow_add_node(&mf, (size_t)c.n, NULL) == PSIMP_OK);
        for (i = 0; i < c.m; ++i) {
            arc_of[i] = (psimp_index)mf.arc_count;
            if (c.eu[i] == c.ev[i]) { arc_of[i] = PSIMP_NONE; continue; }
            CHECK(psimp_maxflow_add_edge(&mf, (psimp_index)c.eu[i], (psimp_index)c.ev[i], c.cap[i], c.rev[i]) == PSIMP_OK);
        }
        for (i = 0; i < c.n; ++i) {
            tr[i] = (trial & 1) ? (double)((int)test_range(0.0, 7.0) - 3) : test_range(-3.0, 3.0);
            c.cs[i] = tr[i] > 0.0 ? tr[i] : 0.0;
            c.ct[i] = tr[i] < 0.0 ? -tr[i] : 0.0;
            CHECK(psimp_maxflow_add_tweights(&mf, (psimp_index)i, c.cs[i], c.ct[i]) == PSIMP_OK);
        }
        CHECK(psimp_maxflow_solve(&mf, NULL) == PSIMP_OK);
        for (i = 0; i < c.m; ++i) if (arc_of[i] != PSIMP_NONE) arc_of[i] = mf.arc_pos[arc_of[i]];
        for (round = 0; round < 4; ++round) {
            for (i = 0; i < c.m; ++i) { /* change some capacities, both ways */
                double nc;
                if (arc_of[i] == PSIMP_NONE || test_uniform() < 0.6) continue;
                nc = test_uniform() < 0.3 ? 0.0 : (trial & 1) ? (double)(int)test_range(0.0, 6.0) : test_range(0.0, 5.0);
                psimp__mf_change_cap(&mf, arc_of[i], nc - c.cap[i]);
                c.cap[i] = nc;
            }
            for (i = 0; i < c.n; ++i) {
                double nt;
                if (test_uniform() < 0.5) continue;
                nt = test_uniform() < 0.2 ? 0.0 : (trial & 1) ? (double)((int)test_range(0.0, 7.0) - 3) : test_range(-3.0, 3.0);
                psimp__mf_change_tr(&mf, (psimp_index)i, nt - tr[i]);
                tr[i] = nt;
                c.cs[i] = nt > 0.0 ? nt : 0.0;
                c.ct[i] = nt < 0.0 ? -nt : 0.0;
            }
            psimp__mf_solve_reuse(&mf);
            best = HUGE_VAL;
            for (s = 0; s < (1u << c.n); ++s) { double e = mf_cut_cost(&c, s); if (e < best) best = e; }
            mask = 0;
            for (i = 0; i < c.n; ++i) if (!psimp_maxflow_is_source_side(&mf, (psimp_index)i)) mask |= 1u << i;
            CHECKM(fabs(mf_cut_cost(&c, mask) - best) <= 1e-9 * (1.0 + fabs(best)), "trial %d round %d: cut %.17g, brute force %.17g",
                   trial, round, mf_cut_cost(&c, mask), best);
            /* the sink side is the smallest minimum-cut sink side: inside every other one (checked with
             * integers: with doubles, rounding in the residuals may break exact ties either way) */
            for (s = 0; (trial & 1) && s < (1u << c.n); ++s)
                if (fabs(mf_cut_cost(&c, s) - best) <= 1e-12 * (1.0 + fabs(best))) CHECKM((s & mask) == mask, "trial %d round %d int %d: s %x mask %x cost %.17g best %.17g maskcost %.17g", trial, round, trial & 1, s, mask, mf_cut_cost(&c, s), best, mf_cut_cost(&c, mask));
        }
        psimp_maxflow_free(&mf);
    }
}

/* A path of 200,000 nodes: search trees 200,000 deep, no recursion to overflow. */
static void test_maxflow_long_chain(void)
{
    psimp_maxflow mf;
    psimp_index i, n = 200000;
    double f = 0.0;
    CHECK(psimp_maxflow_init(&mf, n, n, NULL) == PSIMP_OK);
    CHECK(psimp_maxflow_add_node(&mf, n, NULL) == PSIMP_OK);
    for (i = 0; i + 1 < n; ++i) CHECK(psimp_maxflow_add_edge(&mf, i, i + 1, i == n / 2 ? 0.5 : 1.0 + (double)(i % 3), 0.0) == PSIMP_OK);
    CHECK(psimp_maxflow_add_tweights(&mf, 0, 10.0, 0.0) == PSIMP_OK);
    CHECK(psimp_maxflow_add_tweights(&mf, n - 1, 0.0, 10.0) == PSIMP_OK);
    CHECK(psimp_maxflow_solve(&mf, &f) == PSIMP_OK);
    CHECK(f == 0.5);
    CHECK(psimp_maxflow_is_source_side(&mf, n / 2) && !psimp_maxflow_is_source_side(&mf, n / 2 + 1));
    psimp_maxflow_free(&mf);
}

static void test_maxflow_errors(void)
{
    psimp_maxflow mf;
    psimp_index first = 99;
    double f;
    memset(&mf, 0, sizeof(mf));
    psimp_maxflow_free(&mf); /* zeroed object */
    CHECK(psimp_maxflow_init(NULL, 0, 0, NULL) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_maxflow_init(&mf, 4, 4, NULL) == PSIMP_OK);
    CHECK(psimp_maxflow_add_node(&mf, 3, &first) == PSIMP_OK && first == 0);
    CHECK(psimp_maxflow_add_node(&mf, 2, &first) == PSIMP_OK && first == 3);
    CHECK(psimp_maxflow_add_edge(&mf, 0, 5, 1.0, 1.0) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_maxflow_add_edge(&mf, 0, 1, -1.0, 1.0) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_maxflow_add_edge(&mf, 0, 1, NAN, 1.0) == PSIMP_ERR_NONFINITE);
    CHECK(psimp_maxflow_add_edge(&mf, 0, 1, 1.0, HUGE_VAL) == PSIMP_ERR_NONFINITE);
    CHECK(psimp_maxflow_add_edge(&mf, 2, 2, 1.0, 1.0) == PSIMP_OK); /* ignored */
    CHECK(psimp_maxflow_add_tweights(&mf, 9, 1.0, 1.0) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_maxflow_add_tweights(&mf, 0, NAN, 1.0) == PSIMP_ERR_NONFINITE);
    CHECK(psimp_maxflow_add_tweights(&mf, 0, 5.0, 0.0) == PSIMP_OK);
    CHECK(psimp_maxflow_add_tweights(&mf, 4, 0.0, 5.0) == PSIMP_OK);
    CHECK(psimp_maxflow_add_edge(&mf, 0, 4, 2.0, 0.0) == PSIMP_OK);
    CHECK(psimp_maxflow_solve(&mf, &f) == PSIMP_OK && f == 2.0);
    CHECK(psimp_maxflow_is_source_side(&mf, 0) && !psimp_maxflow_is_source_side(&mf, 4));
    CHECK(psimp_maxflow_is_source_side(&mf, 1)); /* isolated: source side */
    psimp_maxflow_clear(&mf);
    CHECK(mf.node_count == 0 && mf.flow == 0.0);
    CHECK(psimp_maxflow_solve(&mf, &f) == PSIMP_OK && f == 0.0);
    psimp_maxflow_free(&mf);
    psimp_maxflow_free(&mf);
}

/* ---------- labelling problems ---------- */

typedef struct prob {
    psimp_graphcut_problem p;
    double unary[4096];
    psimp_index en[512];
    double w[256];
    double h[16]; /* label heights for the metric pairwise */
    int kind;     /* 0 Potts, 1 |h[a]-h[b]| w, 2 non-metric (h difference squared) */
} prob;

static double pair_fn(void *user, psimp_index e, psimp_index a, psimp_index b)
{
    const prob *q = (const prob *)user;
    double d = q->h[a] - q->h[b];
    if (q->kind == 1) return fabs(d) * q->w[e];
    return d * d * q->w[e];
}

static void prob_random(prob *q, int n, int k, int m, int kind)
{
    int i;
    memset(q, 0, sizeof(*q));
    q->kind = kind;
    q->p.node_count = (size_t)n;
    q->p.label_count = (size_t)k;
    q->p.edge_count = (size_t)m;
    for (i = 0; i < n * k; ++i) q->unary[i] = test_range(0.0, 4.0);
    for (i = 0; i < m; ++i) {
        q->en[2 * i] = (psimp_index)(test_uniform() * n);
        q->en[2 * i + 1] = (psimp_index)(test_uniform() * n);
        q->w[i] = test_range(0.2, 2.0);
    }
    for (i = 0; i < k; ++i) q->h[i] = test_range(0.0, 3.0);
    q->p.unary_dense = q->unary;
    q->p.unary_missing = HUGE_VAL;
    q->p.edge_nodes = q->en;
    q->p.edge_weights = q->w;
    if (kind) { q->p.pairwise = pair_fn; q->p.pairwise_user = q; }
}

/* Global minimum by enumeration of k^n labellings. */
static double brute_global(const psimp_graphcut_problem *p)
{
    psimp_index lab[16];
    size_t i, n = p->node_count;
    double best = HUGE_VAL;
    for (i = 0; i < n; ++i) lab[i] = 0;
    for (;;) {
        double e = psimp_graphcut_energy(p, lab);
        if (e < best) best = e;
        for (i = 0; i < n && ++lab[i] == p->label_count; ++i) lab[i] = 0;
        if (i == n) break;
    }
    return best;
}

/* Best alpha-expansion of `lab` by enumeration of the 2^n switch sets (allowed nodes only). */
static double brute_move(const psimp_graphcut_problem *p, const psimp_index *lab, psimp_index alpha)
{
    psimp_index t[16];
    size_t n = p->node_count, i;
    unsigned s;
    double best = HUGE_VAL;
    for (s = 0; s < (1u << n); ++s) {
        double e;
        for (i = 0; i < n; ++i) t[i] = (s >> i & 1u) ? alpha : lab[i];
        e = psimp_graphcut_energy(p, t);
        if (e < best) best = e;
    }
    return best;
}

static void test_move_optimal(void)
{
    int trial;
    test_seed(21);
    for (trial = 0; trial < 400; ++trial) {
        prob q;
        psimp__gc g;
        psimp_graphcut_options gopt = psimp_graphcut_options_default();
        psimp_index lab[16], alpha;
        int n = 1 + (int)(test_uniform() * 10.0), k = 2 + (int)(test_uniform() * 4.0), i, tried, acc;
        int m = (int)(test_uniform() * 2.5 * n), kind = trial % 2;
        double before, after, best;
        prob_random(&q, n, k, m, kind);
        if (trial % 5 == 0) q.unary[(int)(test_uniform() * n * k)] = HUGE_VAL; /* a forbidden entry */
        for (i = 0; i < n; ++i) {
            lab[i] = (psimp_index)(test_uniform() * k);
            if (!(q.unary[i * k + (int)lab[i]] <= DBL_MAX)) lab[i] = (lab[i] + 1) % (psimp_index)k;
        }
        alpha = (psimp_index)(test_uniform() * k);
        memset(&g, 0, sizeof(g));
        CHECK(psimp__gc_setup(&g, &q.p, &gopt) == PSIMP_OK);
        CHECK(psimp__gc_fix_labels(&g, lab, 1) == PSIMP_OK);
        before = psimp_graphcut_energy(&q.p, lab);
        best = brute_move(&q.p, lab, alpha);
        CHECK(psimp__gc_move(&g, alpha, lab, &tried, &acc) == PSIMP_OK);
        after = psimp_graphcut_energy(&q.p, lab);
        CHECKM(fabs(after - best) <= 1e-9 * (1.0 + fabs(best)), "trial %d: move gives %.17g, best move %.17g (from %.17g)", trial, after, best, before);
        CHECK(after <= before);
        CHECK(acc == (after < before));
        for (i = 0; i < n; ++i) CHECK(q.unary[i * k + (int)lab[i]] <= DBL_MAX);
        psimp__gc_free(&g);
    }
}

/* Every single move of a non-metric problem keeps or lowers the energy. */
static void test_energy_never_increases(void)
{
    int trial;
    test_seed(22);
    for (trial = 0; trial < 200; ++trial) {
        prob q;
        psimp__gc g;
        psimp_graphcut_options gopt = psimp_graphcut_options_default();
        psimp_index lab[16];
        int n = 2 + (int)(test_uniform() * 10.0), k = 3 + (int)(test_uniform() * 4.0), i, step, tried, acc;
        double e0, e1, eb, ea;
        prob_random(&q, n, k, 3 * n, 2);
        for (i = 0; i < 3 * n; ++i) q.w[i] = test_range(-0.5, 2.0) * (trial % 3 == 0 ? -1.0 : 1.0);
        for (i = 0; i < n; ++i) lab[i] = (psimp_index)(test_uniform() * k);
        memset(&g, 0, sizeof(g));
        CHECK(psimp__gc_setup(&g, &q.p, &gopt) == PSIMP_OK);
        CHECK(psimp__gc_fix_labels(&g, lab, 1) == PSIMP_OK);
        e0 = psimp_graphcut_energy(&q.p, lab);
        for (step = 0; step < 3 * k; ++step) {
            CHECK(psimp__gc_move(&g, (psimp_index)(step % k), lab, &tried, &acc) == PSIMP_OK);
            e1 = psimp_graphcut_energy(&q.p, lab);
            CHECKM(e1 <= e0, "trial %d step %d: %.17g -> %.17g", trial, step, e0, e1);
            e0 = e1;
        }
        psimp__gc_free(&g);
        /* and through the public call, from a random start */
        for (i = 0; i < n; ++i) lab[i] = (psimp_index)(test_uniform() * k);
        CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_OK);
        CHECK(ea <= eb);
        CHECK(ea == psimp_graphcut_energy(&q.p, lab));
    }
}

/* 4k expansion moves (alpha = (step * mul + trial) mod k) through g, each checked against the
 * brute-force best expansion from the current labelling. */
static void check_moves(prob *q, psimp__gc *g, psimp_index *lab, int k, int mul, int trial, int mode)
{
    int step, tried, acc;
    for (step = 0; step < 4 * k; ++step) {
        double best, before = psimp_graphcut_energy(&q->p, lab), after;
        psimp_index alpha = (psimp_index)((step * mul + trial) % k);
        best = brute_move(&q->p, lab, alpha);
        CHECK(psimp__gc_move(g, alpha, lab, &tried, &acc) == PSIMP_OK);
        after = psimp_graphcut_energy(&q->p, lab);
        CHECKM(fabs(after - best) <= 1e-9 * (1.0 + fabs(best)), "mode %d trial %d step %d: move gives %.17g, best %.17g (from %.17g)",
               mode, trial, step, after, best, before);
    }
}

/* Random starting labels, the solver's networks kept (mode 0) or rebuilt for every move (mode 1),
 * then check_moves. want_reuse: what g.reuse must be, or -1 for no check. */
static void run_move_sequence(prob *q, int n, int k, int mul, int trial, int mode, int want_reuse)
{
    psimp__gc g;
    psimp_graphcut_options gopt = psimp_graphcut_options_default();
    psimp_index lab[16];
    int i;
    for (i = 0; i < n; ++i) lab[i] = (psimp_index)(test_uniform() * k);
    gopt.reuse_networks = mode ? -1 : 1;
    memset(&g, 0, sizeof(g));
    CHECK(psimp__gc_setup(&g, &q->p, &gopt) == PSIMP_OK);
    if (want_reuse >= 0) CHECK(g.reuse == want_reuse);
    CHECK(psimp__gc_fix_labels(&g, lab, 1) == PSIMP_OK);
    check_moves(q, &g, lab, k, mul, trial, mode);
    psimp__gc_free(&g);
}

/* Sequences of moves through the kept networks (updated between moves) and through rebuilt
 * ones: every move is the best expansion, by brute force. */
static void test_move_sequence_optimal(void)
{
    int trial, mode;
    test_seed(32);
    for (mode = 0; mode < 2; ++mode)
        for (trial = 0; trial < 150; ++trial) {
            prob q;
            int n = 2 + (int)(test_uniform() * 9.0), k = 2 + (int)(test_uniform() * 4.0);
            prob_random(&q, n, k, (int)(test_uniform() * 2.5 * n), trial % 2);
            if (trial % 4 == 0) q.unary[(int)(test_uniform() * n * k)] = HUGE_VAL;
            run_move_sequence(&q, n, k, 7, trial, mode, !mode);
        }
}

/* Sparse candidate lists (partial networks whose edges to nodes outside are unaries; a finite or
 * infinite missing cost): every move through kept and rebuilt networks is the best expansion. */
static void test_sparse_move_sequence_optimal(void)
{
    int trial, mode;
    test_seed(35);
    for (mode = 0; mode < 2; ++mode)
        for (trial = 0; trial < 200; ++trial) {
            prob q;
            psimp_index off[17], cand[96];
            double cost[96];
            int n = 2 + (int)(test_uniform() * 9.0), k = 2 + (int)(test_uniform() * 5.0), i, l, nnz = 0;
            prob_random(&q, n, k, (int)(test_uniform() * 2.5 * n), trial % 3 == 2 ? 0 : 1 + trial % 2);
            if (q.p.pairwise) q.kind = 1; /* a metric: every move exact */
            for (i = 0; i < n; ++i) { /* each label listed with probability 1/2, at least one */
                off[i] = (psimp_index)nnz;
                for (l = 0; l < k; ++l)
                    if (test_uniform() < 0.5 || (l == k - 1 && (int)off[i] == nnz)) {
                        cand[nnz] = (psimp_index)((l + i) % k);
                        cost[nnz++] = test_uniform() < 0.1 ? HUGE_VAL : test_range(0.0, 4.0);
                    }
                if (!(cost[nnz - 1] <= DBL_MAX)) cost[nnz - 1] = 1.0; /* one allowed label */
            }
            off[n] = (psimp_index)nnz;
            q.p.unary_dense = NULL;
            q.p.unary_offsets = off;
            q.p.unary_labels = cand;
            q.p.unary_costs = cost;
            q.p.unary_missing = trial % 5 == 4 ? 2.5 : HUGE_VAL;
            run_move_sequence(&q, n, k, 5, trial, mode, -1);
        }
}

static void test_potts_factor_two(void)
{
    int trial;
    test_seed(23);
    for (trial = 0; trial < 120; ++trial) {
        prob q;
        psimp_index lab[16];
        psimp_graphcut_stats st;
        int n = 2 + (int)(test_uniform() * 6.0), k = 2 + (int)(test_uniform() * 2.0), i;
        psimp_index alpha;
        double eb, ea, opt;
        prob_random(&q, n, k, 2 * n, 0);
        for (i = 0; i < 2 * n; ++i) q.w[i] = test_range(0.5, 6.0); /* strong smoothing: moves matter */
        for (i = 0; i < n; ++i) lab[i] = PSIMP_NONE;
        CHECK(psimp_graphcut_expand_stats(&q.p, NULL, lab, &eb, &ea, &st) == PSIMP_OK);
        CHECK(st.converged == 1);
        opt = brute_global(&q.p);
        CHECKM(ea <= 2.0 * opt + 1e-9, "trial %d: %.17g > 2 * optimum %.17g", trial, ea, opt);
        CHECK(ea >= opt - 1e-9);
        /* a local minimum: no expansion lowers it */
        for (alpha = 0; alpha < (psimp_index)k; ++alpha) CHECK(brute_move(&q.p, lab, alpha) >= ea - 1e-9 * (1.0 + ea));
    }
}

static void test_metric_pairwise(void)
{
    int trial;
    test_seed(24);
    for (trial = 0; trial < 80; ++trial) {
        prob q;
        psimp_index lab[16], alpha;
        int n = 2 + (int)(test_uniform() * 6.0), k = 3 + (int)(test_uniform() * 2.0), i;
        double eb, ea, opt, hmin = HUGE_VAL, hmax = 0.0, dmin = HUGE_VAL, c;
        prob_random(&q, n, k, 2 * n, 1);
        for (i = 0; i < 2 * n; ++i) q.w[i] = test_range(0.5, 3.0);
        for (i = 0; i < n; ++i) lab[i] = PSIMP_NONE;
        CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_OK);
        opt = brute_global(&q.p);
        for (i = 0; i < k; ++i) {
            int j;
            if (q.h[i] < hmin) hmin = q.h[i];
            if (q.h[i] > hmax) hmax = q.h[i];
            for (j = 0; j < i; ++j) if (fabs(q.h[i] - q.h[j]) < dmin) dmin = fabs(q.h[i] - q.h[j]);
        }
        c = (hmax - hmin) / dmin; /* BVZ01: E <= 2 c E* with c = max V / min V over distinct labels */
        CHECK(ea <= 2.0 * c * opt + 1e-9);
        for (alpha = 0; alpha < (psimp_index)k; ++alpha) CHECK(brute_move(&q.p, lab, alpha) >= ea - 1e-9 * (1.0 + ea));
    }
    /* a chain pulled to height 0 at one end and 2 at the other: the metric keeps a label in between
     * cheap, Potts does not care */
    {
        prob q;
        psimp_index lab[16];
        double eb, ea;
        int i;
        memset(&q, 0, sizeof(q));
        q.kind = 1;
        q.h[0] = 0.0; q.h[1] = 1.0; q.h[2] = 2.0;
        q.p.node_count = 3; q.p.label_count = 3; q.p.edge_count = 2;
        for (i = 0; i < 9; ++i) q.unary[i] = 10.0;
        q.unary[0 * 3 + 0] = 0.0; q.unary[2 * 3 + 2] = 0.0; q.unary[1 * 3 + 0] = 0.4; q.unary[1 * 3 + 2] = 0.4;
        q.unary[1 * 3 + 1] = 0.5;
        q.en[0] = 0; q.en[1] = 1; q.en[2] = 1; q.en[3] = 2;
        q.w[0] = q.w[1] = 1.0;
        q.p.unary_dense = q.unary; q.p.unary_missing = HUGE_VAL; q.p.edge_nodes = q.en; q.p.edge_weights = q.w;
        q.p.pairwise = pair_fn; q.p.pairwise_user = &q;
        lab[0] = lab[1] = lab[2] = PSIMP_NONE;
        CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_OK);
        CHECK(lab[0] == 0 && lab[2] == 2);
        CHECK(fabs(ea - brute_global(&q.p)) < 1e-12); /* 0.4 + 2 = 2.4, or 0.5 + 1 + 1 = 2.5 */
    }
}

/* Sparse unaries: node i lists a few labels; 3000 labels in all. */
typedef struct sparse_prob {
    psimp_graphcut_problem p;
    psimp_index *off, *lab, *en;
    double *cost, *w;
} sparse_prob;

static void sparse_make(sparse_prob *s, size_t side, size_t k, size_t per_node)
{
    size_t n = side * side, i, j, m = 0;
    memset(s, 0, sizeof(*s));
    s->off = (psimp_index *)malloc((n + 1) * sizeof(psimp_index));
    s->lab = (psimp_index *)malloc(n * per_node * sizeof(psimp_index));
    s->cost = (double *)malloc(n * per_node * sizeof(double));
    s->en = (psimp_index *)malloc(4 * n * sizeof(psimp_index));
    s->w = (double *)malloc(2 * n * sizeof(double));
    for (i = 0; i < n; ++i) {
        size_t base = (size_t)(test_uniform() * (double)k);
        s->off[i] = (psimp_index)(i * per_node);
        for (j = 0; j < per_node; ++j) { /* distinct labels around base, in no particular order */
            s->lab[i * per_node + j] = (psimp_index)((base + (j * 7 + i) % per_node * 13) % k);
            s->cost[i * per_node + j] = test_range(0.0, 5.0);
        }
        for (j = 0; j < per_node; ++j) {
            size_t t;
            for (t = 0; t < j; ++t) if (s->lab[i * per_node + t] == s->lab[i * per_node + j]) s->lab[i * per_node + j] = (psimp_index)((s->lab[i * per_node + j] + 1) % k), t = (size_t)-1;
        }
        if (i % side + 1 < side) { s->en[2 * m] = (psimp_index)i; s->en[2 * m + 1] = (psimp_index)(i + 1); s->w[m++] = test_range(0.5, 2.0); }
        if (i + side < n) { s->en[2 * m] = (psimp_index)i; s->en[2 * m + 1] = (psimp_index)(i + side); s->w[m++] = test_range(0.5, 2.0); }
    }
    s->off[n] = (psimp_index)(n * per_node);
    s->p.node_count = n;
    s->p.label_count = k;
    s->p.edge_count = m;
    s->p.unary_offsets = s->off;
    s->p.unary_labels = s->lab;
    s->p.unary_costs = s->cost;
    s->p.unary_missing = HUGE_VAL;
    s->p.edge_nodes = s->en;
    s->p.edge_weights = s->w;
}
static void sparse_free(sparse_prob *s) { free(s->off); free(s->lab); free(s->cost); free(s->en); free(s->w); }

static int listed(const sparse_prob *s, size_t i, psimp_index l)
{
    psimp_index t;
    for (t = s->off[i]; t < s->off[i + 1]; ++t) if (s->lab[t] == l) return 1;
    return 0;
}

static void test_many_labels(void)
{
    sparse_prob s;
    psimp_index *lab;
    psimp_graphcut_stats st;
    double eb, ea;
    size_t i, bad = 0;
    test_seed(25);
    sparse_make(&s, 60, 3000, 6);
    lab = (psimp_index *)malloc(s.p.node_count * sizeof(psimp_index));
    for (i = 0; i < s.p.node_count; ++i) lab[i] = PSIMP_NONE;
    CHECK(psimp_graphcut_expand_stats(&s.p, NULL, lab, &eb, &ea, &st) == PSIMP_OK);
    for (i = 0; i < s.p.node_count; ++i) bad += !listed(&s, i, lab[i]);
    CHECK(bad == 0);
    CHECK(ea < eb);
    CHECK(st.converged);
    CHECK(st.moves_accepted > 0);
    CHECK(fabs(ea - psimp_graphcut_energy(&s.p, lab)) == 0.0);
    /* finite missing cost: every label allowed everywhere (smaller, it is dense work) */
    sparse_free(&s);
    sparse_make(&s, 12, 300, 4);
    s.p.unary_missing = 3.0;
    for (i = 0; i < s.p.node_count; ++i) lab[i] = PSIMP_NONE;
    CHECK(psimp_graphcut_expand(&s.p, NULL, lab, &eb, &ea) == PSIMP_OK);
    CHECK(ea <= eb);
    sparse_free(&s);
    free(lab);
}

static void test_cheapest_start(void)
{
    /* sparse with a finite missing cost: the lowest unlisted label wins a tie with a listed one */
    psimp_index off[3] = {0, 2, 3}, labs[3] = {3, 0, 1};
    double costs[3] = {1.0, 2.0, 1.0};
    psimp_index lab[2] = {PSIMP_NONE, PSIMP_NONE};
    psimp_graphcut_problem p;
    double eb, ea;
    memset(&p, 0, sizeof(p));
    p.node_count = 2; p.label_count = 4;
    p.unary_offsets = off; p.unary_labels = labs; p.unary_costs = costs;
    p.unary_missing = 1.0;
    CHECK(psimp_graphcut_expand(&p, NULL, lab, &eb, &ea) == PSIMP_OK);
    CHECK(lab[0] == 1 && lab[1] == 0); /* node 0: labels 1, 2 cost 1 (missing), 3 costs 1 -> 1 */
    CHECK(eb == 2.0 && ea == 2.0);
    p.unary_missing = 0.5;
    lab[0] = lab[1] = PSIMP_NONE;
    CHECK(psimp_graphcut_expand(&p, NULL, lab, &eb, &ea) == PSIMP_OK);
    CHECK(lab[0] == 1 && lab[1] == 0 && ea == 1.0);
    p.unary_missing = HUGE_VAL;
    lab[0] = lab[1] = PSIMP_NONE;
    CHECK(psimp_graphcut_expand(&p, NULL, lab, &eb, &ea) == PSIMP_OK);
    CHECK(lab[0] == 3 && lab[1] == 1 && ea == 2.0);
}

static void test_forbidden(void)
{
    int trial;
    test_seed(26);
    for (trial = 0; trial < 50; ++trial) {
        prob q;
        psimp_index lab[16];
        int n = 8, k = 4, i;
        double eb, ea;
        prob_random(&q, n, k, 16, trial % 2);
        for (i = 0; i < n * k; ++i) if (test_uniform() < 0.4 && i % k != i / k % k) q.unary[i] = HUGE_VAL;
        for (i = 0; i < 16; ++i) q.w[i] = 5.0; /* smoothing pushes towards forbidden labels */
        for (i = 0; i < n; ++i) lab[i] = (psimp_index)(test_uniform() * k); /* may start forbidden */
        CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_OK);
        for (i = 0; i < n; ++i) CHECK(q.unary[i * k + (int)lab[i]] <= DBL_MAX);
        CHECK(ea <= eb && ea - ea == 0.0);
    }
    { /* a node with no allowed label */
        prob q;
        psimp_index lab[4] = {0, 0, 0, 0}, keep[4] = {0, 1, 0, 1};
        double eb = 1.0, ea = 1.0;
        prob_random(&q, 4, 2, 3, 0);
        q.unary[2] = q.unary[3] = HUGE_VAL;
        memcpy(lab, keep, sizeof(lab));
        CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
        CHECK(memcmp(lab, keep, sizeof(lab)) == 0 && eb == 0.0 && ea == 0.0);
    }
}

/* Kept and rebuilt networks give the same result (the smallest minimum cut is unique). */
static void test_reuse_matches_rebuild(void)
{
    sparse_prob s;
    psimp_graphcut_options a = psimp_graphcut_options_default(), b = psimp_graphcut_options_default();
    psimp_index *la, *lb;
    double eb1, ea1, eb2, ea2;
    size_t i;
    int round;
    test_seed(33);
    for (round = 0; round < 2; ++round) {
        sparse_make(&s, 30, round ? 200 : 12, round ? 8 : 12);
        la = (psimp_index *)malloc(s.p.node_count * sizeof(psimp_index));
        lb = (psimp_index *)malloc(s.p.node_count * sizeof(psimp_index));
        for (i = 0; i < s.p.node_count; ++i) la[i] = lb[i] = PSIMP_NONE;
        a.reuse_networks = 1;
        b.reuse_networks = -1;
        CHECK(psimp_graphcut_expand(&s.p, &a, la, &eb1, &ea1) == PSIMP_OK);
        CHECK(psimp_graphcut_expand(&s.p, &b, lb, &eb2, &ea2) == PSIMP_OK);
        CHECK(eb1 == eb2);
        CHECKM(fabs(ea1 - ea2) <= 1e-9 * fabs(ea1), "reuse %.17g, rebuild %.17g", ea1, ea2);
        free(la); free(lb);
        sparse_free(&s);
    }
}

static void test_determinism(void)
{
    sparse_prob s;
    psimp_index *a, *b;
    double eb1, ea1, eb2, ea2;
    size_t i;
    test_seed(27);
    sparse_make(&s, 40, 50, 8);
    a = (psimp_index *)malloc(s.p.node_count * sizeof(psimp_index));
    b = (psimp_index *)malloc(s.p.node_count * sizeof(psimp_index));
    for (i = 0; i < s.p.node_count; ++i) a[i] = b[i] = PSIMP_NONE;
    CHECK(psimp_graphcut_expand(&s.p, NULL, a, &eb1, &ea1) == PSIMP_OK);
    CHECK(psimp_graphcut_expand(&s.p, NULL, b, &eb2, &ea2) == PSIMP_OK);
    CHECK(memcmp(a, b, s.p.node_count * sizeof(psimp_index)) == 0);
    CHECK(memcmp(&ea1, &ea2, sizeof(double)) == 0 && memcmp(&eb1, &eb2, sizeof(double)) == 0);
    /* running again from the result changes nothing (a fixed point) */
    CHECK(psimp_graphcut_expand(&s.p, NULL, b, &eb2, &ea2) == PSIMP_OK);
    CHECK(memcmp(a, b, s.p.node_count * sizeof(psimp_index)) == 0 && ea2 == ea1 && eb2 == ea1);
    free(a); free(b);
    sparse_free(&s);
}

static int cancel_after(void *user, const char *stage, double fraction)
{
    int *count = (int *)user;
    (void)fraction;
    if (strcmp(stage, "graphcut") != 0) return 1;
    return --*count <= 0;
}

static void test_cancel_and_cycles(void)
{
    sparse_prob s;
    psimp_index *lab, *keep;
    psimp_graphcut_options o = psimp_graphcut_options_default();
    psimp_graphcut_stats st;
    double eb, ea;
    int count = 3;
    size_t i;
    test_seed(28);
    sparse_make(&s, 20, 30, 5);
    lab = (psimp_index *)malloc(s.p.node_count * sizeof(psimp_index));
    keep = (psimp_index *)malloc(s.p.node_count * sizeof(psimp_index));
    for (i = 0; i < s.p.node_count; ++i) keep[i] = lab[i] = PSIMP_NONE;
    o.progress = cancel_after;
    o.progress_user = &count;
    CHECK(psimp_graphcut_expand_stats(&s.p, &o, lab, &eb, &ea, &st) == PSIMP_ERR_CANCELLED);
    CHECK(memcmp(lab, keep, s.p.node_count * sizeof(psimp_index)) == 0 && st.moves_tried == 0);
    o = psimp_graphcut_options_default();
    o.max_cycles = 1;
    CHECK(psimp_graphcut_expand_stats(&s.p, &o, lab, &eb, &ea, &st) == PSIMP_OK);
    CHECK(st.cycles == 1 && ea <= eb);
    free(lab); free(keep);
    sparse_free(&s);
}

static double nan_pair(void *user, psimp_index e, psimp_index a, psimp_index b)
{
    (void)user; (void)a; (void)b;
    return e == 1 ? NAN : 1.0;
}

static void test_bad_inputs(void)
{
    prob q;
    psimp_index lab[8], keep[8];
    psimp_index off[3] = {0, 2, 3}, labs[3] = {1, 1, 0};
    double costs[3] = {1.0, 2.0, 1.0};
    int i;
    double eb, ea;
    psimp_result r;
    test_seed(29);
    prob_random(&q, 6, 3, 5, 0);
    for (i = 0; i < 6; ++i) keep[i] = lab[i] = (psimp_index)(i % 3);
    CHECK(psimp_graphcut_expand(NULL, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
    CHECK(psimp_graphcut_expand(&q.p, NULL, NULL, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
    q.en[3] = 6;
    CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
    q.en[3] = 1;
    lab[2] = 3;
    CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
    lab[2] = keep[2];
    q.unary[4] = NAN;
    CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_NONFINITE);
    q.unary[4] = -HUGE_VAL;
    CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_NONFINITE);
    q.unary[4] = 1.0;
    q.w[2] = NAN;
    CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_NONFINITE);
    q.w[2] = HUGE_VAL;
    CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_NONFINITE);
    q.w[2] = 1.0;
    q.p.label_count = 0;
    CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
    q.p.label_count = 3;
    q.p.pairwise = nan_pair;
    for (i = 0; i < 6; ++i) lab[i] = PSIMP_NONE;
    CHECK(psimp_graphcut_expand(&q.p, NULL, lab, &eb, &ea) == PSIMP_ERR_NONFINITE);
    for (i = 0; i < 6; ++i) CHECK(lab[i] == PSIMP_NONE);
    q.p.pairwise = NULL;
    CHECK(memcmp(lab, keep, 0) == 0);
    /* sparse: a label listed twice, a label out of range, decreasing offsets */
    {
        psimp_graphcut_problem p;
        memset(&p, 0, sizeof(p));
        p.node_count = 2; p.label_count = 2;
        p.unary_offsets = off; p.unary_labels = labs; p.unary_costs = costs; p.unary_missing = HUGE_VAL;
        lab[0] = lab[1] = PSIMP_NONE;
        CHECK(psimp_graphcut_expand(&p, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
        labs[1] = 0;
        r = psimp_graphcut_expand(&p, NULL, lab, &eb, &ea);
        CHECKM(r == PSIMP_OK, "%s", psimp_result_string(r));
        labs[2] = 2;
        CHECK(psimp_graphcut_expand(&p, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
        labs[2] = 0;
        off[1] = 4;
        CHECK(psimp_graphcut_expand(&p, NULL, lab, &eb, &ea) == PSIMP_ERR_INVALID_ARGUMENT);
        off[1] = 2;
        p.unary_missing = NAN;
        CHECK(psimp_graphcut_expand(&p, NULL, lab, &eb, &ea) == PSIMP_ERR_NONFINITE);
        p.unary_missing = HUGE_VAL;
        CHECK(psimp_graphcut_energy(&p, lab) == 2.0); /* labels 1 (cost 1), 0 (cost 1) */
        lab[0] = 5;
        CHECK(psimp_graphcut_energy(&p, lab) != psimp_graphcut_energy(&p, lab)); /* NaN */
        p.node_count = 0; p.edge_count = 0;
        CHECK(psimp_graphcut_expand(&p, NULL, NULL, &eb, &ea) == PSIMP_OK && eb == 0.0 && ea == 0.0);
    }
}

/* A grid large enough (about 7 MB of kept networks) for the expansion's one block: the same
 * labels, bit for bit, as without it (its allocation, the first one, failed: every array then
 * comes from the allocator), for Potts, a metric pairwise term and sparse unaries with a
 * finite unary_missing (full networks with their own unaries); the block is hinted once,
 * aligned to 2 MiB. */
static double arena_pair(void *user, psimp_index e, psimp_index a, psimp_index b)
{
    const double *w = (const double *)user;
    return w[e] * fabs((double)a - (double)b);
}

static void test_arena(void)
{
    const size_t side = 120, n = side * side, k = 8;
    double *unary = (double *)malloc(n * k * sizeof(double)), *w = (double *)malloc(2 * n * sizeof(double));
    double *cost = (double *)malloc(n * 2 * sizeof(double));
    psimp_index *en = (psimp_index *)malloc(4 * n * sizeof(psimp_index)), *off = (psimp_index *)malloc((n + 1) * sizeof(psimp_index));
    psimp_index *sl = (psimp_index *)malloc(n * 2 * sizeof(psimp_index));
    psimp_index *la = (psimp_index *)malloc(n * sizeof(psimp_index)), *lb = (psimp_index *)malloc(n * sizeof(psimp_index));
    size_t i, m = 0;
    int kind;
    test_seed(41);
    for (i = 0; i < n * k; ++i) unary[i] = test_range(0.0, 10.0);
    for (i = 0; i < n; ++i) {
        if (i % side + 1 < side) { en[2 * m] = (psimp_index)i; en[2 * m + 1] = (psimp_index)(i + 1); w[m++] = test_range(0.0, 3.0); }
        if (i + side < n) { en[2 * m] = (psimp_index)i; en[2 * m + 1] = (psimp_index)(i + side); w[m++] = test_range(0.0, 3.0); }
        off[i] = (psimp_index)(2 * i);
        sl[2 * i] = (psimp_index)(i % k);
        sl[2 * i + 1] = (psimp_index)((i / side) % k == i % k ? (i + 1) % k : (i / side) % k);
        cost[2 * i] = test_range(0.0, 4.0);
        cost[2 * i + 1] = test_range(0.0, 4.0);
    }
    off[n] = (psimp_index)(2 * n);
    for (kind = 0; kind < 3; ++kind) {
        psimp_graphcut_problem p;
        psimp_graphcut_stats sa, sb;
        double eba, eaa, ebb, eab;
        psimp_result ra, rb;
        memset(&p, 0, sizeof(p));
        p.node_count = n;
        p.label_count = k;
        p.edge_count = m;
        p.edge_nodes = en;
        p.edge_weights = w;
        if (kind == 2) {
            p.unary_offsets = off;
            p.unary_labels = sl;
            p.unary_costs = cost;
            p.unary_missing = 5.0;
        } else {
            p.unary_dense = unary;
            p.unary_missing = HUGE_VAL;
        }
        if (kind == 1) { p.pairwise = arena_pair; p.pairwise_user = w; }
        for (i = 0; i < n; ++i) la[i] = lb[i] = PSIMP_NONE;
        hint_calls = hint_misaligned = 0;
        ra = psimp_graphcut_expand_stats(&p, NULL, la, &eba, &eaa, &sa);
        CHECKM(hint_calls == 1 && hint_misaligned == 0, "kind %d: %ld hints, %ld misaligned", kind, hint_calls, hint_misaligned);
        test_alloc_reset(0); /* the block's allocation fails: no block */
        rb = psimp_graphcut_expand_stats(&p, NULL, lb, &ebb, &eab, &sb);
        CHECK(test_fail_happened);
        test_alloc_reset(-1);
        CHECK(hint_calls == 1);
        CHECK(ra == PSIMP_OK && rb == PSIMP_OK);
        CHECKM(memcmp(la, lb, n * sizeof(psimp_index)) == 0, "kind %d: labels differ with and without the block", kind);
        CHECK(memcmp(&eaa, &eab, sizeof(double)) == 0 && memcmp(&eba, &ebb, sizeof(double)) == 0);
        CHECK(sa.moves_tried == sb.moves_tried && sa.moves_accepted == sb.moves_accepted && sa.moves_accepted > 0);
        CHECK(eaa < eba);
    }
    free(unary); free(w); free(cost); free(en); free(off); free(sl); free(la); free(lb);
}

/* The gain of a move (its switching nodes read from the solved network) on Potts problems with
 * random labellings and self-loops: the Potts sums equal the general ones bit for bit, and the
 * true change of energy. White box: the private setup, build and gain of the expansion. */
static void test_potts_gain(void)
{
    int trial;
    test_seed(43);
    for (trial = 0; trial < 200; ++trial) {
        prob q;
        psimp__gc g;
        psimp_graphcut_options o = psimp_graphcut_options_default();
        psimp_index lab[12], after[12], alpha;
        size_t i;
        prob_random(&q, 12, 4, 30, 0);
        if (trial % 3 == 0) q.en[1] = q.en[0]; /* a self-loop */
        if (trial % 4 == 1) q.p.edge_weights = NULL;
        for (i = 0; i < 12; ++i) lab[i] = (psimp_index)(test_uniform() * 4.0);
        memset(&g, 0, sizeof(g));
        o.reuse_networks = trial % 2 ? 1 : -1;
        CHECK(psimp__gc_setup(&g, &q.p, &o) == PSIMP_OK);
        CHECK(psimp__gc_fix_labels(&g, lab, 1) == PSIMP_OK);
        for (alpha = 0; alpha < 4; ++alpha) {
            psimp__gc_net *net = g.reuse ? &g.nets[alpha] : &g.nets[0];
            size_t ns = 0, t;
            double d1, d2, m1, m2, e0, e1;
            CHECK(psimp__gc_net_build(&g, net, alpha, lab) == PSIMP_OK);
            for (t = 0; t < net->nv; ++t)
                if (net->sink[t] && net->parent[t] != PSIMP_NONE && lab[net->var[t]] != alpha) g.list[ns++] = (psimp_index)t;
            d1 = psimp__gc_gain(&g, net, alpha, lab, g.list, ns, &m1);
            g.potts = 0;
            d2 = psimp__gc_gain(&g, net, alpha, lab, g.list, ns, &m2);
            g.potts = 1;
            CHECKM(memcmp(&d1, &d2, sizeof(double)) == 0 && m1 == m2, "trial %d alpha %u: %.17g against %.17g", trial, (unsigned)alpha, d1, d2);
            memcpy(after, lab, sizeof(lab));
            for (t = 0; t < ns; ++t) after[net->var[g.list[t]]] = alpha;
            e0 = psimp_graphcut_energy(&q.p, lab);
            e1 = psimp_graphcut_energy(&q.p, after);
            CHECKM(fabs((e1 - e0) - d1) <= 1e-9 * (1.0 + m1), "trial %d alpha %u: gain %.17g, true %.17g", trial, (unsigned)alpha, d1, e1 - e0);
            CHECK(d1 <= 1e-9 * (1.0 + m1)); /* an optimal Potts move never raises the energy */
            for (t = 0; t < g.n; ++t) CHECK(g.swf[t] == 0); /* left clear for the next move */
        }
        psimp__gc_free(&g);
    }
}

static void test_fault_injection(void)
{
    sparse_prob s;
    psimp_index *lab;
    psimp_result r;
    double eb, ea;
    size_t i;
    test_seed(30);
    sparse_make(&s, 8, 20, 4);
    lab = (psimp_index *)malloc(s.p.node_count * sizeof(psimp_index));
    FAULT_INJECT(r, { for (i = 0; i < s.p.node_count; ++i) lab[i] = PSIMP_NONE;
                      r = psimp_graphcut_expand(&s.p, NULL, lab, &eb, &ea); });
    s.p.unary_missing = 2.0;
    FAULT_INJECT(r, { for (i = 0; i < s.p.node_count; ++i) lab[i] = PSIMP_NONE;
                      r = psimp_graphcut_expand(&s.p, NULL, lab, &eb, &ea);
                      if (r != PSIMP_OK) CHECK(lab[0] == PSIMP_NONE); });
    {
        psimp_graphcut_options o = psimp_graphcut_options_default();
        o.reuse_networks = -1;
        FAULT_INJECT(r, { for (i = 0; i < s.p.node_count; ++i) lab[i] = PSIMP_NONE;
                          r = psimp_graphcut_expand(&s.p, &o, lab, &eb, &ea); });
        s.p.unary_missing = HUGE_VAL;
        FAULT_INJECT(r, { for (i = 0; i < s.p.node_count; ++i) lab[i] = PSIMP_NONE;
                          r = psimp_graphcut_expand(&s.p, &o, lab, &eb, &ea); });
    }
    free(lab);
    sparse_free(&s);
    { /* dense: full networks (Potts, metric), and partial ones (a forbidden entry), kept and rebuilt */
        int kind, mode;
        for (kind = 0; kind < 3; ++kind)
            for (mode = 0; mode < 2; ++mode) {
                prob q;
                psimp_graphcut_options o = psimp_graphcut_options_default();
                psimp_index dl[12];
                prob_random(&q, 12, 3, 24, kind == 1);
                if (kind == 2) q.unary[5] = HUGE_VAL;
                o.reuse_networks = mode ? -1 : 1;
                FAULT_INJECT(r, { for (i = 0; i < 12; ++i) dl[i] = PSIMP_NONE;
                                  r = psimp_graphcut_expand(&q.p, &o, dl, &eb, &ea); });
            }
    }
    FAULT_INJECT(r, { psimp_maxflow mf; psimp_index k;
                      r = psimp_maxflow_init(&mf, 2, 1, NULL);
                      for (k = 0; r == PSIMP_OK && k < 40; ++k) r = psimp_maxflow_add_node(&mf, 1, NULL);
                      for (k = 0; r == PSIMP_OK && k < 39; ++k) r = psimp_maxflow_add_edge(&mf, k, k + 1, 1.0, 2.0);
                      if (r == PSIMP_OK) r = psimp_maxflow_add_tweights(&mf, 0, 5.0, 0.0);
                      if (r == PSIMP_OK) r = psimp_maxflow_add_tweights(&mf, 39, 0.0, 5.0);
                      if (r == PSIMP_OK) { double f; r = psimp_maxflow_solve(&mf, &f); CHECK(f == 1.0); }
                      psimp_maxflow_free(&mf); });
    {
        const char *text = "# t\nnodes 3 labels 2 edges 2\n1 2\n2 1\n0 0\n0 1 1\n1 2 0.5\n";
        FAULT_INJECT(r, { psimp_graphcut_text t; r = psimp_graphcut_parse_text(text, strlen(text), NULL, &t, NULL);
                          psimp_graphcut_text_free(&t); });
    }
}

/* ---------- text format ---------- */

static psimp_result parse_str(const char *s, psimp_graphcut_text *t, psimp_diag *d)
{
    return psimp_graphcut_parse_text(s, strlen(s), NULL, t, d);
}

static void test_parse_text(void)
{
    const char *good = "# a comment\n\n  # indented comment\nnodes 3 labels 2 edges 2\r\n1 2\n 2\t1 \n0 inf\n# between\n0 1 1.5\n1 2 0.5\n\n";
    psimp_graphcut_text t;
    psimp_diag d;
    psimp_index lab[3] = {PSIMP_NONE, PSIMP_NONE, PSIMP_NONE};
    double eb, ea;
    char buf[4096];
    FILE *f;
    size_t got;
    const char *path = "/tmp/psimp_test_graphcut.txt";
    f = fopen(path, "wb");
    CHECK(f != NULL);
    if (!f) return;
    fputs(good, f);
    fclose(f);
    f = fopen(path, "rb");
    CHECK(f != NULL);
    if (!f) return;
    got = fread(buf, 1, sizeof(buf), f);
    fclose(f);
    remove(path);
    CHECK(psimp_graphcut_parse_text(buf, got, NULL, &t, &d) == PSIMP_OK);
    CHECK(t.problem.node_count == 3 && t.problem.label_count == 2 && t.problem.edge_count == 2);
    CHECK(t.unary[0] == 1.0 && t.unary[3] == 1.0 && t.unary[4] == 0.0 && !(t.unary[5] <= DBL_MAX));
    CHECK(t.edge_nodes[2] == 1 && t.edge_nodes[3] == 2 && t.edge_weights[0] == 1.5);
    CHECK(psimp_graphcut_expand(&t.problem, NULL, lab, &eb, &ea) == PSIMP_OK);
    CHECK(eb == 1.0 + 1.0 + 0.0 + 1.5 + 0.5 && lab[2] == 0);
    CHECK(ea <= eb);
    psimp_graphcut_text_free(&t);
    psimp_graphcut_text_free(&t);

    CHECK(parse_str("", &t, &d) == PSIMP_ERR_PARSE);
    CHECK(parse_str("nodes 2 labels 2\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 1);
    CHECK(parse_str("#c\nnodes 2 labels 2 edges 0 extra\n1 1\n1 1\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 2);
    CHECK(parse_str("nodes 2 labels 2 edges 0\n1 1\n1\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 3);
    CHECK(parse_str("nodes 2 labels 2 edges 0\n1 1\n1 1 1\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 3);
    CHECK(parse_str("nodes 2 labels 2 edges 0\n1 1\n1 x\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 3);
    CHECK(parse_str("nodes 2 labels 2 edges 0\n1 1\n1 nan\n", &t, &d) == PSIMP_ERR_NONFINITE && d.line == 3);
    CHECK(parse_str("nodes 2 labels 2 edges 0\n1 1\n1 -inf\n", &t, &d) == PSIMP_ERR_NONFINITE);
    CHECK(parse_str("nodes 2 labels 1 edges 1\n1\n1\n0 2 1\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 4);
    CHECK(parse_str("nodes 2 labels 1 edges 1\n1\n1\n0 -1 1\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 4);
    CHECK(parse_str("nodes 2 labels 1 edges 1\n1\n1\n0 1 inf\n", &t, &d) == PSIMP_ERR_NONFINITE && d.line == 4);
    CHECK(parse_str("nodes 2 labels 1 edges 1\n1\n1\n0 1\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 4);
    CHECK(parse_str("nodes 2 labels 1 edges 1\n1\n1\n0 1 1\n5\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 5);
    CHECK(parse_str("nodes 2 labels 1 edges 2\n1\n1\n0 1 1\n", &t, &d) == PSIMP_ERR_PARSE);
    CHECK(parse_str("nodes 2 labels 0 edges 0\n", &t, &d) == PSIMP_ERR_PARSE);
    CHECK(parse_str("nodes 99999999999999999999 labels 1 edges 0\n", &t, &d) == PSIMP_ERR_PARSE);
    /* a header announcing 4e9 costs in a tiny file must not allocate them */
    test_alloc_reset(-1);
    CHECK(parse_str("nodes 2000000 labels 2000 edges 0\n1 1\n", &t, &d) == PSIMP_ERR_PARSE && d.line == 1);
    CHECK(test_alloc_count == 0);
    CHECK(t.unary == NULL && t.problem.node_count == 0);
    CHECK(parse_str("nodes 0 labels 0 edges 0\n", &t, &d) == PSIMP_OK && t.problem.node_count == 0);
    psimp_graphcut_text_free(&t);
    CHECK(psimp_graphcut_parse_text(NULL, 4, NULL, &t, &d) == PSIMP_ERR_INVALID_ARGUMENT);
    {   /* not NUL-terminated: the parser must stop at `size` */
        char raw[32];
        memcpy(raw, "nodes 1 labels 1 edges 0\n7", 26);
        memset(raw + 26, '9', 6);
        CHECK(psimp_graphcut_parse_text(raw, 26, NULL, &t, &d) == PSIMP_OK && t.unary[0] == 7.0);
        psimp_graphcut_text_free(&t);
    }
}

/* Garbage in: never a crash, always a result code (run under ASan in the suite). */
static void test_parse_garbage(void)
{
    static const char *seeds[] = {"nodes 3 labels 2 edges 2\n1 2\n2 1\n0 0\n0 1 1\n1 2 0.5\n",
                                  "nodes 2 labels 3 edges 1\n1 2 3\n4 5 6\n0 1 2\n"};
    char buf[128];
    int trial;
    test_seed(31);
    for (trial = 0; trial < 4000; ++trial) {
        const char *s = seeds[trial % 2];
        size_t len = strlen(s), i, flips = 1 + (size_t)(test_uniform() * 4.0);
        psimp_graphcut_text t;
        psimp_result r;
        memcpy(buf, s, len);
        for (i = 0; i < flips; ++i) buf[(size_t)(test_uniform() * (double)len)] = "0123456789 \n#-.einfa\t"[(int)(test_uniform() * 22.0)];
        r = psimp_graphcut_parse_text(buf, (size_t)(test_uniform() * (double)(len + 1)), NULL, &t, NULL);
        if (r == PSIMP_OK) {
            psimp_index lab[8];
            double eb, ea;
            for (i = 0; i < t.problem.node_count && i < 8; ++i) lab[i] = PSIMP_NONE;
            if (t.problem.node_count <= 8) {
                r = psimp_graphcut_expand(&t.problem, NULL, lab, &eb, &ea);
                CHECK(r == PSIMP_OK || r == PSIMP_ERR_INVALID_ARGUMENT);
                if (r == PSIMP_OK) CHECK(ea <= eb);
            }
        }
        psimp_graphcut_text_free(&t);
    }
}

int main(void)
{
    RUN(test_maxflow_bruteforce);
    RUN(test_maxflow_edmonds_karp);
    RUN(test_maxflow_incremental);
    RUN(test_maxflow_long_chain);
    RUN(test_maxflow_errors);
    RUN(test_move_optimal);
    RUN(test_move_sequence_optimal);
    RUN(test_sparse_move_sequence_optimal);
    RUN(test_energy_never_increases);
    RUN(test_potts_factor_two);
    RUN(test_metric_pairwise);
    RUN(test_many_labels);
    RUN(test_cheapest_start);
    RUN(test_forbidden);
    RUN(test_determinism);
    RUN(test_reuse_matches_rebuild);
    RUN(test_cancel_and_cycles);
    RUN(test_bad_inputs);
    RUN(test_fault_injection);
    RUN(test_arena);
    RUN(test_potts_gain);
    RUN(test_parse_text);
    RUN(test_parse_garbage);
    return TEST_END();
}
