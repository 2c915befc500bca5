/* impl_shared.c - the implementation compiled once for the tests that use the public API only
 * (SHARED_IMPL_TESTS in the Makefile, built with -DPSIMP_TEST_SHARED_IMPL): every test that
 * compiles the whole header costs as much as its run, and `make test` builds all of them. */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
