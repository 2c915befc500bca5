/* polysimp reconstruct: (being written) */
#include "polysimp_cli.h"
#include <stdio.h>
int psimp_cli_reconstruct(int argc, char **argv)
{
    (void)argc; (void)argv;
    return cli_fail("reconstruct", "this subcommand is not built yet");
}
