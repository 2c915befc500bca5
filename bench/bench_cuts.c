/* bench/bench_cuts.c - buildings cut by the data's edge, as every tile of a survey cuts some:
 * generated towns (examples/psimp_synth.h, SYNTH_SCENE_TOWN) cropped by a straight cut at
 * several places along x and along y, each crop given to psimp_reconstruct with its classes and
 * without them, measured against the truth (examples/psimp_eval.h): buildings, valid solids,
 * building RMS (the issue 16 bound is 1.5 sigma + 5 cm = 0.125 m on these scenes), the share
 * within 0.1 m, ground RMS, roof area without points. A building cut to a sliver of a metre or two
 * is where it fails: a roof half whose outline is as narrow as the outline's own tolerance.
 * Never asserts.
 *
 *   bench_cuts [SEED0 SEED1]   town seeds SEED0 .. SEED1 (default 55 .. 58)
 *
 * Prints one line per crop and a summary: crops, crops above the bound, mean building RMS. */
#define _POSIX_C_SOURCE 199309L
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include "psimp_synth.h"
#include "psimp_eval.h"
#include "bench_util.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CUTS_BOUND (1.5 * 0.05 + 0.05) /* the generator's sigma is 5 cm */

typedef struct cuts_sum { int runs, over, invalid; double rms_sum, worst; } cuts_sum;

/* The crop s (synth_city_crop) reconstructed with or without its classes, against the truth. */
static void cuts_run(const synth_city *s, unsigned long long seed, int axis, double frac, int use_classes, cuts_sum *sum)
{
    psimp_pointcloud c = synth_city_cloud(s), truth;
    psimp_reconstruct_options o = psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_eval_options eo = psimp_eval_options_default();
    psimp_eval_report er;
    psimp_mesh m;
    double t0;
    psimp_result r;
    c.labels = NULL;
    o.classes.no_classes = !use_classes;
    t0 = bench_cpu_ms();
    r = psimp_reconstruct(&c, &o, &m, &rep);
    sum->runs++;
    if (r != PSIMP_OK) {
        printf("seed %llu %s < %.2f classes %d: %s at %s\n", seed, axis ? "y" : "x", frac, use_classes,
               psimp_result_string(r), rep.failed_stage ? rep.failed_stage : "?");
        sum->over++;
        return;
    }
    truth = c;
    truth.classification = s->true_cls;
    if (psimp_eval_mesh(&truth, &m, &eo, &er) != PSIMP_OK) memset(&er, 0, sizeof er);
    printf("seed %llu %s < %.2f classes %d: points %zu buildings %zu valid %zu building_rms %.4f within %.3f "
           "ground_rms %.4f bare %.4f ms %.0f%s\n",
           seed, axis ? "y" : "x", frac, use_classes, c.count, rep.lift.buildings, rep.lift.valid_solids,
           er.building.rms, er.building.within_fraction, er.ground.rms, er.roof_uncovered_fraction,
           bench_cpu_ms() - t0, er.building.rms > CUTS_BOUND ? "  over" : "");
    sum->over += er.building.rms > CUTS_BOUND;
    sum->invalid += rep.lift.valid_solids != rep.lift.buildings;
    sum->rms_sum += er.building.rms;
    if (er.building.rms > sum->worst) sum->worst = er.building.rms;
    psimp_mesh_free(&m);
}

int main(int argc, char **argv)
{
    static const double fracs[] = {0.2, 0.35, 0.5, 0.65, 0.8};
    unsigned long long s0 = argc > 2 ? strtoull(argv[1], NULL, 10) : 55, s1 = argc > 2 ? strtoull(argv[2], NULL, 10) : 58, seed;
    cuts_sum sum;
    memset(&sum, 0, sizeof sum);
    printf("bench_cuts: polysimp %s, towns %llu .. %llu cut along x and y at %d places, with and without classes\n",
           psimp_version_string(), s0, s1, (int)(sizeof fracs / sizeof fracs[0]));
    for (seed = s0; seed <= s1; ++seed) {
        size_t k;
        int axis, cl;
        for (axis = 0; axis < 2; ++axis)
            for (k = 0; k < sizeof fracs / sizeof fracs[0]; ++k) {
                synth_city s;
                double lo = HUGE_VAL, hi = -HUGE_VAL;
                size_t i;
                if (synth_city_make_scene(SYNTH_SCENE_TOWN, seed, 0, &s) != 0) {
                    printf("seed %llu: no scene\n", seed);
                    return 1;
                }
                for (i = 0; i < s.point_count; ++i) {
                    if (s.xyz[3 * i + axis] < lo) lo = s.xyz[3 * i + axis];
                    if (s.xyz[3 * i + axis] > hi) hi = s.xyz[3 * i + axis];
                }
                synth_city_crop(&s, axis, lo + fracs[k] * (hi - lo));
                for (cl = 0; cl <= 1; ++cl) cuts_run(&s, seed, axis, fracs[k], cl, &sum);
                synth_city_free(&s);
            }
    }
    printf("summary: crops %d, building rms above %.3f m: %d, invalid solids in %d, mean building rms %.4f, worst %.4f, "
           "peak %ld KiB\n",
           sum.runs, CUTS_BOUND, sum.over, sum.invalid, sum.runs ? sum.rms_sum / sum.runs : 0.0, sum.worst, peak_kb());
    return 0;
}
