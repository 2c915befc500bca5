/* polysimp graphcut: (being written) */
#include "polysimp_cli.h"
#include <stdio.h>
int psimp_cli_graphcut(int argc, char **argv)
{
    (void)argc; (void)argv;
    return cli_fail("graphcut", "this subcommand is not built yet");
}
