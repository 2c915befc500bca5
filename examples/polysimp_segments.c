/* polysimp segments: (being written) */
#include "polysimp_cli.h"
#include <stdio.h>
int psimp_cli_segments(int argc, char **argv)
{
    (void)argc; (void)argv;
    return cli_fail("segments", "this subcommand is not built yet");
}
