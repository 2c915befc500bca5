/* tests/test_limits.c - the caps that end a loop in PSIMP_ERR_LIMIT, reached on purpose: the
 * augmentation cap of the max-flow solves (set to a fraction of a path per node here, so that
 * any solve that needs an augmenting path stops), through psimp_maxflow_solve, the graph cut and
 * the lift. The normal value is tested everywhere else (the other tests never reach it). */
#include "test.h"
#define PSIMP__MF_AUGMENT_PER_NODE 1e-3
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"

static void test_maxflow_cap(void)
{
    psimp_maxflow mf;
    psimp_index first;
    double flow = 1.0;
    int k;
    /* s -> 0 -> 1 -> 2 -> 3 -> t: the greedy pass moves nothing through inner arcs, a path must */
    CHECK(psimp_maxflow_init(&mf, 4, 3, NULL) == PSIMP_OK);
    CHECK(psimp_maxflow_add_node(&mf, 4, &first) == PSIMP_OK);
    for (k = 0; k < 3; ++k) CHECK(psimp_maxflow_add_edge(&mf, (psimp_index)k, (psimp_index)(k + 1), 2.0 + k, 0.0) == PSIMP_OK);
    CHECK(psimp_maxflow_add_tweights(&mf, 0, 5.0, 0.0) == PSIMP_OK);
    CHECK(psimp_maxflow_add_tweights(&mf, 3, 0.0, 5.0) == PSIMP_OK);
    CHECK(psimp_maxflow_solve(&mf, &flow) == PSIMP_ERR_LIMIT);
    CHECK(flow == 0.0 && mf.solved == 0);
    psimp_maxflow_free(&mf);
}

static void test_graphcut_and_lift_cap(void)
{
    size_t W = 12, n = W * W, i, j, e = 0;
    double u[12 * 12 * 2];
    psimp_index en[4 * 12 * 12], lab[12 * 12];
    psimp_graphcut_problem pr;
    double eb = 1, ea = 1;
    synth_options so = synth_options_default();
    synth_scene s;
    psimp_pointcloud c;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_mesh m;
    psimp_result r;
    test_seed(9);
    for (i = 0; i < 2 * n; ++i) u[i] = test_range(0.0, 2.0);
    for (i = 0; i < W; ++i)
        for (j = 0; j < W; ++j) {
            if (i + 1 < W) { en[2 * e] = (psimp_index)(i * W + j); en[2 * e + 1] = (psimp_index)((i + 1) * W + j); e++; }
            if (j + 1 < W) { en[2 * e] = (psimp_index)(i * W + j); en[2 * e + 1] = (psimp_index)(i * W + j + 1); e++; }
        }
    memset(&pr, 0, sizeof pr);
    pr.node_count = n; pr.label_count = 2; pr.edge_count = e;
    pr.unary_dense = u; pr.edge_nodes = en;
    for (i = 0; i < n; ++i) lab[i] = PSIMP_NONE;
    CHECK(psimp_graphcut_expand(&pr, NULL, lab, &eb, &ea) == PSIMP_ERR_LIMIT);
    for (i = 0; i < n; ++i) if (lab[i] != PSIMP_NONE) break;
    CHECK(i == n && eb == 0.0 && ea == 0.0);
    /* the pipeline: the lift's graph cut stops, the run names the lift */
    so.seed = 2;
    so.building_count = 1;
    CHECK(synth_make(&so, &s) == 0);
    c = synth_cloud(&s);
    c.labels = NULL;
    o.no_roles = 1;
    r = psimp_reconstruct(&c, &o, &m, &rep);
    CHECKM(r == PSIMP_ERR_LIMIT, "%s", psimp_result_string(r));
    CHECK(rep.failed_stage && strcmp(rep.failed_stage, "lift") == 0 && m.face_count == 0 && m.positions == NULL);
    psimp_mesh_free(&m);
    synth_free(&s);
}

int main(void)
{
    RUN(test_maxflow_cap);
    RUN(test_graphcut_and_lift_cap);
    return TEST_END();
}
