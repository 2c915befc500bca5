/* tests/link_impl.c - the one translation unit with the implementation, for test_link. */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
