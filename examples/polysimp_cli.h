/* examples/polysimp_cli.h - shared pieces of the polysimp command-line program.
 * Each subcommand lives in examples/polysimp_<name>.c; examples/polysimp.c dispatches. */
#ifndef POLYSIMP_CLI_H
#define POLYSIMP_CLI_H
#include "polysimp.h"

int psimp_cli_partition(int argc, char **argv);
int psimp_cli_planes(int argc, char **argv);
int psimp_cli_segments(int argc, char **argv);
int psimp_cli_graphcut(int argc, char **argv);
int psimp_cli_reconstruct(int argc, char **argv);
int psimp_cli_ground(int argc, char **argv);
int psimp_cli_tile(int argc, char **argv);
int psimp_cli_reconstruct_tiles(int argc, char **argv);

/* Milliseconds of wall-clock time since an arbitrary start (monotonic where available). */
double cli_now_ms(void);
/* Peak resident memory of this process in KiB (0 when unknown). */
long cli_peak_kb(void);
/* 1 when `s` ends with `suffix` (case-insensitive). */
int cli_ends_with(const char *s, const char *suffix);
/* Parses a finite double / a non-negative int for option `opt`; prints an error and returns 0 on
 * failure. */
int cli_parse_double(const char *opt, const char *s, double *out);
int cli_parse_int(const char *opt, const char *s, int *out);
/* Prints "polysimp: <what>: <message>" to stderr and returns 1 (the exit status). */
int cli_fail(const char *what, const char *message);
/* Progress on stderr ("stage 42%"), throttled; returns 0 (never cancels). user: int *quiet. */
int cli_progress(void *user, const char *stage, double fraction);
#endif
