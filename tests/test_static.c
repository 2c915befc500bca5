/* tests/test_static.c - two POLYSIMP_STATIC copies (this file and static_other.c) in one program. */
#define POLYSIMP_STATIC
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <stdio.h>
#include "build_all_sections.h"

int static_other_version(void);

int main(void)
{
    int bad = build_all_sections() + (static_other_version() != PSIMP_VERSION);
    printf("%s two static copies\n", bad ? "FAIL" : "pass");
    printf("%d passed, %d failed\n", bad ? 0 : 1, bad ? 1 : 0);
    return bad != 0;
}
