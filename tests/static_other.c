/* tests/static_other.c - a second POLYSIMP_STATIC copy of the library, linked into test_static:
 * the two copies must not collide. */
#define POLYSIMP_STATIC
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"

int static_other_version(void);
int static_other_version(void) { return psimp_version_string()[0] == '0' ? PSIMP_VERSION : -1; }
