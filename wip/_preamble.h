/* polysimp.h v0.1.0 - point clouds of cities to concise, regular 3D building models. MIT, see end of file.

   An implementation of "Simplification of 2D Polygonal Partitions via Point-line Projective
   Duality, and Application to Urban Reconstruction": planes and line segments from a point cloud,
   a kinetic partition of the plane, its simplification by Riemannian gradient descent with robust
   combinatorial merges, and a graph-cut lift to a 2.5D mesh. C99, no dependencies but libc/libm.

   QUICK START
     In exactly one C or C++ file:
         #define POLYSIMP_IMPLEMENTATION
         #include "polysimp.h"
     Everywhere else just #include "polysimp.h".

   CONFIGURATION (define before the include that has POLYSIMP_IMPLEMENTATION, unless noted)
     POLYSIMP_IMPLEMENTATION  unset        compile the implementation in this file
     POLYSIMP_STATIC          unset        everything `static` (define it everywhere you include)
     POLYSIMP_API             extern       linkage of public functions (define it everywhere)
     POLYSIMP_MALLOC(ctx, sz)              malloc(sz)      define all three or none;
     POLYSIMP_REALLOC(ctx, p, old, sz)     realloc(p, sz)  ctx is the alloc_ctx of the options,
     POLYSIMP_FREE(ctx, p, sz)             free(p)         sz may be 0 when unknown
     POLYSIMP_ASSERT(x)       assert(x)    internal invariants; ((void)0) silences it
     POLYSIMP_NO_STDIO        unset        drops the FILE and path helpers; memory readers stay

   PROMISES
     No global or static mutable state: every function is reentrant, distinct objects may be used
     from different threads, nothing starts threads. Every allocation goes through the hooks with
     the alloc_ctx of the call's options, and is freed on every error path. Outputs are zeroed on
     failure; every *_free accepts a zeroed object and may be called twice. Same input, options
     and build give bit-identical output. Double precision throughout the geometric core, in a
     normalized frame (centre at 0, scene in the unit disk); options stay in world units (metres).
     x87 builds (FLT_EVAL_METHOD != 0) and -ffast-math are not supported.

   CONTENTS (search for the tag; each appears twice: declarations, then implementation)
     >>core       version, configuration, result codes, common types, allocation
     >>geom2      homogeneous 2D lines and points (paper 6.1)
     >>exact      exact orientation predicates (floating-point expansions)
     >>partition  the partition structure, its frame and its validator
     >>kinetic    kinetic partition of 2D segments (paper 5)
     >>simplify   energy, Riemannian gradient, robust reductions (paper 6, appendix A)
     >>io         PLY, OBJ, XYZ, LAS readers and writers; segment text files
     >>cloud      kd-tree, normals, plane detection by region growing (paper 4)
     >>segments   3D line segments and their projection to 2D (paper 4)
     >>graphcut   max-flow and alpha-expansion
     >>lift       labelling cells with planes, the 2.5D mesh (paper 7)
     >>mesh       mesh checker and CityJSON writer
     >>svg        SVG pictures of partitions and meshes
     >>pipeline   psimp_reconstruct: the whole pipeline in one call

   The ABI is not promised across minor versions; new option fields go at the end.
*/
#ifndef POLYSIMP_H
#define POLYSIMP_H

#include <stddef.h>
#include <stdint.h>

#ifndef POLYSIMP_API
#  ifdef POLYSIMP_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define PSIMP_API static __attribute__((unused))
#    else
#      define PSIMP_API static
#    endif
#  else
#    define PSIMP_API extern
#  endif
#else
#  define PSIMP_API POLYSIMP_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

