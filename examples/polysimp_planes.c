/* polysimp planes: (being written) */
#include "polysimp_cli.h"
#include <stdio.h>
int psimp_cli_planes(int argc, char **argv)
{
    (void)argc; (void)argv;
    return cli_fail("planes", "this subcommand is not built yet");
}
