/* tests/test.h - the tiny test runner and the counting, failure-injecting allocator.
 * Include it before polysimp.h: it routes POLYSIMP_MALLOC/REALLOC/FREE through the counters.
 * Each test program ends with TEST_END(), which prints "N passed, N failed". */
#ifndef PSIMP_TEST_H
#define PSIMP_TEST_H
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#if defined(__GNUC__) || defined(__clang__)
#define TEST_UNUSED __attribute__((unused))
#else
#define TEST_UNUSED
#endif

static long test_live_blocks;     /* blocks allocated and not yet freed */
static long test_alloc_count;     /* allocations since the last test_alloc_reset */
static long test_fail_at = -1;    /* index of the allocation that fails, -1 for none */
static int  test_fail_happened;

TEST_UNUSED static void test_alloc_reset(long fail_at)
{
    test_alloc_count = 0;
    test_fail_at = fail_at;
    test_fail_happened = 0;
}
TEST_UNUSED static void *test_malloc(void *ctx, size_t n)
{
    void *p;
    (void)ctx;
    if (test_fail_at >= 0 && test_alloc_count++ == test_fail_at) { test_fail_happened = 1; return NULL; }
    if (test_fail_at < 0) test_alloc_count++;
    p = malloc(n ? n : 1);
    if (p) test_live_blocks++;
    return p;
}
TEST_UNUSED static void *test_realloc(void *ctx, void *p, size_t old_size, size_t n)
{
    void *q;
    (void)ctx; (void)old_size;
    if (!p) return test_malloc(ctx, n);
    if (test_fail_at >= 0 && test_alloc_count++ == test_fail_at) { test_fail_happened = 1; return NULL; }
    if (test_fail_at < 0) test_alloc_count++;
    q = realloc(p, n ? n : 1);
    return q;
}
TEST_UNUSED static void test_free(void *ctx, void *p, size_t size)
{
    (void)ctx; (void)size;
    if (p) { test_live_blocks--; free(p); }
}
#define POLYSIMP_MALLOC(ctx, size) test_malloc((ctx), (size))
#define POLYSIMP_REALLOC(ctx, ptr, old_size, new_size) test_realloc((ctx), (ptr), (old_size), (new_size))
#define POLYSIMP_FREE(ctx, ptr, size) test_free((ctx), (ptr), (size))

static int test_failed_checks, test_passed, test_failed;
#define CHECK(cond) do { if (!(cond)) { \
    fprintf(stderr, "  %s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #cond); \
    test_failed_checks++; } } while (0)
/* CHECK with a printf-style explanation */
#define CHECKM(cond, ...) do { if (!(cond)) { \
    fprintf(stderr, "  %s:%d: CHECK(%s) failed: ", __FILE__, __LINE__, #cond); \
    fprintf(stderr, __VA_ARGS__); fputc('\n', stderr); test_failed_checks++; } } while (0)
#define RUN(fn) do { int before_ = test_failed_checks; long live_ = test_live_blocks; \
    test_alloc_reset(-1); fn(); \
    if (test_live_blocks != live_) { fprintf(stderr, "  %s leaked %ld blocks\n", #fn, test_live_blocks - live_); test_failed_checks++; } \
    if (test_failed_checks == before_) { test_passed++; printf("pass %s\n", #fn); } \
    else { test_failed++; printf("FAIL %s\n", #fn); } fflush(stdout); } while (0)
/* ACCEPT(fn): an acceptance test of an issue target that the code does not meet yet. `make test`
 * skips it (and says so); `make test-acceptance` (PSIMP_ACCEPTANCE=1) runs it like RUN. */
static int test_skipped;
#define ACCEPT(fn) do { if (getenv("PSIMP_ACCEPTANCE")) RUN(fn); else { test_skipped++; \
    printf("skip %s (open acceptance target: make test-acceptance)\n", #fn); } } while (0)
#define TEST_END() (test_skipped ? printf("%d passed, %d failed, %d skipped\n", test_passed, test_failed, test_skipped) \
                                 : printf("%d passed, %d failed\n", test_passed, test_failed), test_failed ? 1 : 0)

/* Deterministic random numbers for tests (xorshift64*). */
static unsigned long long test_rng_state = 88172645463325252ULL;
TEST_UNUSED static void test_seed(unsigned long long s) { test_rng_state = s ? s : 88172645463325252ULL; }
TEST_UNUSED static double test_uniform(void) /* [0, 1) */
{
    test_rng_state ^= test_rng_state >> 12;
    test_rng_state ^= test_rng_state << 25;
    test_rng_state ^= test_rng_state >> 27;
    return (double)((test_rng_state * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}
TEST_UNUSED static double test_range(double lo, double hi) { return lo + (hi - lo) * test_uniform(); }

/* Fault injection: runs `body` (a statement that sets `res_var`, a psimp_result, and frees what it
 * made) failing the 0th, 1st, ... allocation until a run succeeds without an injected failure.
 * Every failed run must return PSIMP_ERR_OUT_OF_MEMORY and leave no block alive. */
#define FAULT_INJECT(res_var, body) do { long k_; for (k_ = 0; k_ < 100000; ++k_) { \
    long live0_ = test_live_blocks; test_alloc_reset(k_); body; \
    CHECKM(test_live_blocks == live0_, "fault at allocation %ld leaked %ld blocks", k_, test_live_blocks - live0_); \
    if (!test_fail_happened) { CHECK((res_var) == PSIMP_OK); break; } \
    CHECKM((res_var) == PSIMP_ERR_OUT_OF_MEMORY, "fault at allocation %ld gave %d", k_, (int)(res_var)); \
    } test_alloc_reset(-1); } while (0)
#endif
