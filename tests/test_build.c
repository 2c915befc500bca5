/* tests/test_build.c - the header in one C99 translation unit with the default allocator; the
 * header included twice before and after the implementation macro; one call per section. */
#include "polysimp.h"
#include "polysimp.h"
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "polysimp.h"
#include <stdio.h>
#include "build_all_sections.h"

int main(void)
{
    int bad = build_all_sections();
    printf("%s build_all_sections\n", bad ? "FAIL" : "pass");
    printf("%d passed, %d failed\n", bad ? 0 : 1, bad ? 1 : 0);
    return bad != 0;
}
