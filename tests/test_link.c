/* tests/test_link.c - declarations only; links against link_impl.c (par's linkage test). */
#include "polysimp.h"
#include <stdio.h>
#include "build_all_sections.h"

int main(void)
{
    int bad = build_all_sections();
    printf("%s build_all_sections (declarations only, linked)\n", bad ? "FAIL" : "pass");
    printf("%d passed, %d failed\n", bad ? 0 : 1, bad ? 1 : 0);
    return bad != 0;
}
