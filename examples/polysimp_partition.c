/* polysimp partition: (being written) */
#include "polysimp_cli.h"
#include <stdio.h>
int psimp_cli_partition(int argc, char **argv)
{
    (void)argc; (void)argv;
    return cli_fail("partition", "this subcommand is not built yet");
}
