/* examples/polysimp_cli.h - shared pieces of the polysimp command-line program.
 * Each subcommand lives in examples/polysimp_<name>.c; examples/polysimp.c dispatches. */
#ifndef POLYSIMP_CLI_H
#define POLYSIMP_CLI_H
#include "polysimp.h"
#include <stdio.h>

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

/* ---- one option vocabulary (examples/polysimp_options.c) ----
 * cli_option_STAGE(o, v, opt) takes the option `o`, with `v` the next argument (NULL at the
 * end), into the stage's options. It returns CLI_OPT_NONE (not one of the stage's),
 * CLI_OPT_FLAG (taken, no value), CLI_OPT_VALUE (taken with v: skip it) or CLI_OPT_BAD (bad or
 * missing value, message printed). The names and checks are the same in every subcommand;
 * older spellings are aliases (--distance, --angle, --min-size, --min-length, --no-boundaries,
 * --margin; --progress of graphcut). */
enum { CLI_OPT_BAD = -1, CLI_OPT_NONE = 0, CLI_OPT_FLAG = 1, CLI_OPT_VALUE = 2 };
typedef struct cli_common { int stats, quiet, ascii; } cli_common;
int cli_option_common(const char *o, cli_common *c);                                     /* --stats --quiet --ascii */
int cli_option_planes(const char *o, const char *v, psimp_plane_options *po);            /* --plane-distance ... */
int cli_option_segments(const char *o, const char *v, psimp_segment_options *so);        /* --min-segment ... */
int cli_option_kinetic(const char *o, const char *v, psimp_kinetic_options *ko);         /* --crossings ... */
int cli_option_simplify(const char *o, const char *v, psimp_simplify_options *so);       /* --lambda1 ... */
int cli_option_lift(const char *o, const char *v, psimp_lift_options *lo);               /* --epsilon-z ... */
int cli_option_ground(const char *o, const char *v, psimp_ground_options *go);           /* --ground-cell ... */
int cli_option_terrain(const char *o, const char *v, psimp_class_options *co);           /* ground's, --terrain-cell */
/* The usage lines of each group, for the subcommands' help texts. */
void cli_usage_planes(FILE *f);
void cli_usage_segments(FILE *f);
void cli_usage_kinetic(FILE *f);
void cli_usage_simplify(FILE *f);
void cli_usage_ground(FILE *f);
void cli_usage_terrain(FILE *f);
#endif
