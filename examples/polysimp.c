/* polysimp - command-line driver of polysimp.h: every stage on real files.
 *
 *   polysimp partition   IN.txt -o OUT.svg|OUT.obj|OUT.txt [options] [--stats]
 *   polysimp planes      IN.ply|obj|xyz|las|laz -o OUT.ply [options] [--stats]
 *   polysimp ground      IN.ply|obj|xyz|las|laz -o OUT.ply [--no-classes] [options] [--stats]
 *   polysimp segments    IN.ply|obj|xyz|las|laz -o OUT.txt [--svg OUT.svg] [--stats]
 *   polysimp graphcut    IN.txt [-o OUT.txt] [--stats]
 *   polysimp reconstruct IN.ply|obj|xyz|las -o OUT.obj|OUT.ply|OUT.city.json [options] [--stats]
 *   polysimp tile        IN... -o DIR [--size M] [--overlap M]
 *   polysimp reconstruct-tiles DIR -o OUT.city.jsonl [-j N] [--stats]
 *
 * `polysimp SUBCOMMAND --help` lists each one's options. Errors go to stderr with exit status 1.
 * Build: make (gives build/polysimp). */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */
#if defined(__linux__)
#define _DEFAULT_SOURCE /* madvise */
#include <sys/mman.h>
#endif
#if defined(__linux__) && defined(MADV_HUGEPAGE)
/* Reading millions of points spends most of its time in first-touch page faults (about 170 MB/s
 * of PLY on our VM, 1,800 MB/s with this): the library's hint for large output blocks (>>io in
 * polysimp.h) asks for transparent huge pages. */
static void cli_advise_large(void *p, size_t bytes) { (void)madvise(p, bytes, MADV_HUGEPAGE); }
#define POLYSIMP_ADVISE_LARGE(ptr, bytes) cli_advise_large((ptr), (bytes))
#endif
#define POLYSIMP_IMPLEMENTATION
#include "polysimp_cli.h"
#include <stdio.h>
#if defined(_WIN32)
#include <io.h>
#define cli_isatty(f) _isatty(_fileno(f))
#else
#include <unistd.h>
#define cli_isatty(f) isatty(fileno(f))
#endif
#include <string.h>
#include <ctype.h>
#include <stdlib.h>
#include <time.h>

double cli_now_ms(void)
{
    struct timespec t;
    if (clock_gettime(CLOCK_MONOTONIC, &t) != 0) return 1000.0 * (double)clock() / (double)CLOCKS_PER_SEC;
    return 1000.0 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}

long cli_peak_kb(void)
{
    long kb = 0;
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    if (!f) return 0;
    while (fgets(line, sizeof line, f))
        if (strncmp(line, "VmHWM:", 6) == 0) { kb = strtol(line + 6, NULL, 10); break; }
    fclose(f);
    return kb;
}

int cli_ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), m = strlen(suffix), i;
    if (n < m) return 0;
    for (i = 0; i < m; ++i)
        if (tolower((unsigned char)s[n - m + i]) != tolower((unsigned char)suffix[i])) return 0;
    return 1;
}

int cli_parse_double(const char *opt, const char *s, double *out)
{
    char *end;
    double v;
    if (!s) { fprintf(stderr, "polysimp: %s needs a value\n", opt); return 0; }
    v = strtod(s, &end);
    if (end == s || *end != '\0' || !(v - v == 0.0)) {
        fprintf(stderr, "polysimp: %s: '%s' is not a finite number\n", opt, s);
        return 0;
    }
    *out = v;
    return 1;
}

int cli_parse_int(const char *opt, const char *s, int *out)
{
    char *end;
    long v;
    if (!s) { fprintf(stderr, "polysimp: %s needs a value\n", opt); return 0; }
    v = strtol(s, &end, 10);
    if (end == s || *end != '\0' || v < 0 || v > 1000000000L) {
        fprintf(stderr, "polysimp: %s: '%s' is not a non-negative integer\n", opt, s);
        return 0;
    }
    *out = (int)v;
    return 1;
}

int cli_fail(const char *what, const char *message)
{
    fprintf(stderr, "polysimp: %s: %s\n", what, message);
    return 1;
}

/* Progress is for a person watching: a log (stderr not a terminal) gets errors only. The state
 * is this program's own (one thread): whether stderr is a terminal, and the last line written,
 * so that a line is written only when its whole percent or its stage changes. */
int cli_progress(void *user, const char *stage, double fraction)
{
    static int terminal = -1, last_percent = -1;
    static const char *last_stage = NULL;
    const int *quiet = (const int *)user;
    int percent = (int)(fraction * 100.0 + 0.5);
    if (quiet && *quiet) return 0;
    if (terminal < 0) terminal = cli_isatty(stderr);
    if (!terminal || (stage == last_stage && percent == last_percent)) return 0;
    last_stage = stage;
    last_percent = percent;
    fprintf(stderr, "\r%-12s %3d%%", stage, percent);
    if (fraction >= 1.0) fputc('\n', stderr);
    return 0;
}

static void usage(FILE *f)
{
    fprintf(f,
            "polysimp %s - point clouds of cities to concise, regular 3D building models\n"
            "usage:\n"
            "  polysimp partition   IN.txt -o OUT.svg|OUT.obj|OUT.txt [options] [--stats]\n"
            "  polysimp planes      IN.ply|obj|xyz|las|laz -o OUT.ply [options] [--stats]\n"
            "  polysimp ground      IN.ply|obj|xyz|las|laz -o OUT.ply [--no-classes] [options] [--stats]\n"
            "  polysimp segments    IN.ply|obj|xyz|las|laz -o OUT.txt [--svg OUT.svg] [--stats]\n"
            "  polysimp graphcut    IN.txt [-o OUT.txt] [--stats]\n"
            "  polysimp reconstruct IN -o OUT.obj|OUT.ply|OUT.city.json [options] [--stats]\n"
            "  polysimp tile        IN... -o DIR [--size M] [--overlap M]\n"
            "  polysimp reconstruct-tiles DIR -o OUT.city.jsonl [-j N] [--stats]\n"
            "'polysimp SUBCOMMAND --help' lists the options of each.\n",
            psimp_version_string());
}

int main(int argc, char **argv)
{
    static const struct { const char *name; int (*run)(int, char **); } cmds[] = {
        {"partition", psimp_cli_partition},   {"planes", psimp_cli_planes},
        {"segments", psimp_cli_segments},     {"graphcut", psimp_cli_graphcut},
        {"reconstruct", psimp_cli_reconstruct}, {"ground", psimp_cli_ground},
        {"tile", psimp_cli_tile},             {"reconstruct-tiles", psimp_cli_reconstruct_tiles},
    };
    size_t i;
    if (argc < 2) { usage(stderr); return 1; }
    if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) { usage(stdout); return 0; }
    if (!strcmp(argv[1], "--version")) { printf("polysimp %s\n", psimp_version_string()); return 0; }
    for (i = 0; i < sizeof cmds / sizeof cmds[0]; ++i)
        if (!strcmp(argv[1], cmds[i].name)) return cmds[i].run(argc - 1, argv + 1);
    fprintf(stderr, "polysimp: unknown subcommand '%s'\n", argv[1]);
    usage(stderr);
    return 1;
}
