/* =========================================================================
 * >>simplify   Energy, Riemannian gradient, robust reductions (paper 6, A)   [api]
 * =========================================================================
 * Simplifies a partition in place: lines move by Riemannian gradient descent on
 *   E = E_fidelity + lambda1 E_concurrent + lambda2 E_orthogonality        (eq. 1, 3-7, 11-12)
 * interlaced with combinatorial reductions (line fusion, point fusion, removal; 6.4, appendix A)
 * until a round makes none (Algorithm 1). Units: every option is in world units (metres, degrees)
 * and converted once to the normalized frame (R = 1) of the partition; E is measured in m^2, so
 * lambda1 is in metres (about the longest edge that a one-segment line collapses by translation)
 * and lambda2 in m^2 (rotating a segment of length l by d rad costs l^2 d^2 / 8; the pull to 90
 * degrees wins when d < 4 lambda2 / l^2). After every round the partition passes
 * psimp_partition_check at tolerance PSIMP_SIMPLIFY_TOLERANCE (normalized units). */

/* After every round the partition passes psimp_partition_check at this tolerance (normalized
 * frame, R = 1): rebuilt vertices lie on all their lines within it (in practice within 1e-12, as
 * fused points are made concurrent by refitting their extra lines). */
#define PSIMP_SIMPLIFY_TOLERANCE 1e-7

/* Called after each outer round with the partition as it now is (valid). Return non-zero to
 * cancel: psimp_simplify then returns PSIMP_ERR_CANCELLED and leaves that partition. */
typedef int (*psimp_simplify_callback_fn)(void *user, int iteration, double energy, size_t lines,
                                          size_t vertices, size_t faces, const psimp_partition *p);

typedef struct psimp_simplify_options {
    double lambda1;     /* metres, >= 0; weight of concurrency (eq. 1, 6); 0 turns it off. Default 0.6 */
    double lambda2;     /* m^2, >= 0; weight of orthogonality (eq. 1, 7); 0 turns it off. Default 20 */
    double epsilon;     /* metres; largest |det| (edge length times sines) pulled to an edge
                           collapse (eq. 6); <= 0 means default 0.5 */
    double alpha_max;   /* degrees; largest deviation from 90 pulled to exact orthogonality
                           (eq. 7); <= 0 means default 5 */
    double l_min;       /* metres; eq. 3 rotation stabilization; <= 0 means default 1 */
    double alpha0;      /* first step of each round (unitless; 1 is a Newton step of the fidelity
                           term; a step never turns a line by more than alpha_max / 4 nor moves it
                           by more than epsilon / 4); <= 0 means default 0.5 */
    double r;           /* step ratio alpha_k = alpha0 r^k (eq. 12 schedule); once a whole descent
                           reduces nothing, the rounds go on with r^(1/4) (so that coupled L1 terms
                           settle exactly) until one again reduces nothing; outside (0, 1) means
                           default 0.8 */
    double alpha_min;   /* a round's descent stops when alpha <= alpha_min (Algorithm 1); small
                           enough for terms to fall below eta; <= 0 means default 1e-13 */
    double d_p;         /* normalized frame (R = 1): points closer than this are one point
                           (appendix A); <= 0 means default 1e-5 */
    double d_l;         /* normalized frame: lines with ||L -+ L'|| below this are one line;
                           <= 0 means default 1e-5. eta = d_p d_l^2 / (5 (1 + R^2)) (eq. 13) */
    int max_rounds;     /* bound on outer rounds; <= 0 means default 400 */
    void *alloc_ctx;    /* unused: the rebuilt arrays belong to the partition, so every allocation
                           uses p->alloc_ctx */
    psimp_simplify_callback_fn callback; /* may be NULL; after each outer round */
    void *callback_user;
    psimp_progress_fn progress;          /* may be NULL; stage "simplify", fraction of max_rounds */
    void *progress_user;
} psimp_simplify_options;

/* The defaults above, chosen on jittered rectilinear building partitions in metres. */
PSIMP_API psimp_simplify_options psimp_simplify_options_default(void);

typedef struct psimp_simplify_stats {
    size_t lines_in, lines_out, vertices_in, vertices_out, faces_in, faces_out;
    int iterations;          /* outer rounds run */
    size_t gradient_steps;   /* accepted gradient steps, over all rounds */
    size_t line_merges, point_merges, point_removals; /* reductions of kinds (a), (b1), (b2) */
    double energy_before, energy_after; /* eq. 1 in m^2 */
    size_t rejected_lines;   /* line steps halved by the validity guard of the descent */
    int rejected_rounds;     /* rounds whose merges were all undone: the rebuilt partition stayed
                                invalid after the retries (then the round's descent is kept only
                                if it is valid) */
} psimp_simplify_stats;

/* Simplifies p in place (paper Algorithm 1). opt may be NULL for defaults; out_stats may be NULL.
 * Returns PSIMP_OK; PSIMP_ERR_INVALID_ARGUMENT (bad options, no frame); PSIMP_ERR_OUT_OF_MEMORY;
 * PSIMP_ERR_CANCELLED. On any error p is left valid, at the last completed round.
 * Cost per round: O(T) per gradient step (T = number of triplets, linear in the edges; the retries
 * of blocked lines are local) times about log(alpha_min / alpha0) / log(r) steps, plus the
 * reductions: O(n log n) per propagation pass and per rebuild attempt. */
PSIMP_API psimp_result psimp_simplify(psimp_partition *p, const psimp_simplify_options *opt,
                                      psimp_simplify_stats *out_stats);

/* eta = d_p d_l^2 / (5 (1 + R^2)) (eq. 13): below it a triplet's |det| proves a reduction. */
PSIMP_API double psimp_simplify_eta(double d_p, double d_l, double radius);

/* Energy (eq. 1) of p's current lines in the normalized frame (that is E_world / scale^2), and if
 * out_derivative is not NULL (3 doubles per line) its Euclidean derivative D_i = dE/d(a, b, c) in
 * the normalized frame (sub-gradients: sign(0) = 0; zero where a min clamps; zero for box lines,
 * which never move and carry no fidelity). The terms are those psimp_simplify uses: triplets from
 * edges and from vertices with three or more lines, pairs of lines meeting at vertices (box lines
 * take part). opt may be NULL; out_energy may be NULL. Returns PSIMP_OK or an error. */
PSIMP_API psimp_result psimp_simplify_energy(const psimp_partition *p, const psimp_simplify_options *opt,
                                             double *out_energy, double *out_derivative);

/* Riemannian gradient of one line (eq. 11): U (U^T M U)^-1 U^T D, U = [[-b,0],[a,0],[0,1]].
 * metric: the full M_i of eq. 3 (m00 m01 m02 m11 m12 m22, l_min term included). Writes 3 doubles;
 * the result is tangent to the cylinder (orthogonal to (a, b, 0)). Returns 0 when the metric is
 * singular on the tangent plane (then a Euclidean gradient U U^T D is written). */
PSIMP_API int psimp_simplify_line_gradient(psimp_line2 line, const double metric[6], const double derivative[3],
                                           double out_gradient[3]);
/* One step of eq. 12: normalize(line - alpha gradient); a^2 + b^2 = 1 afterwards. */
PSIMP_API psimp_line2 psimp_simplify_line_step(psimp_line2 line, const double gradient[3], double alpha);

/* Appendix A cases for a triplet (Li, Lj, Lk) with P_ij = Li x Lj, P_ik = Li x Lk. */
enum {
    PSIMP_REDUCE_NONE = 0,      /* none holds */
    PSIMP_REDUCE_LINES_IJ = 1,  /* (a) ||Li -+ Lj|| < d_l */
    PSIMP_REDUCE_LINES_IK = 2,
    PSIMP_REDUCE_LINES_JK = 3,
    PSIMP_REDUCE_POINTS = 4,    /* (b1) ||P_ij - P_ik|| < d_p */
    PSIMP_REDUCE_OUTSIDE = 5    /* (b2) P_ij or P_ik outside the disk of radius R (or at infinity) */
};
/* Which reduction applies to the triplet, testing (a), then (b1), then (b2). Lines normalized. */
PSIMP_API int psimp_simplify_classify(psimp_line2 li, psimp_line2 lj, psimp_line2 lk, double d_p, double d_l,
                                      double radius);
