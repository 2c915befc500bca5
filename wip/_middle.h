#ifdef __cplusplus
}
#endif
#endif /* POLYSIMP_H */

/* ######################################################################### */
/*                              IMPLEMENTATION                               */
/* ######################################################################### */
#if defined(POLYSIMP_IMPLEMENTATION) && !defined(PSIMP__IMPLEMENTATION_DONE)
#define PSIMP__IMPLEMENTATION_DONE

#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <float.h>
#include <assert.h>
#include <limits.h>
#ifndef POLYSIMP_NO_STDIO
#include <stdio.h>
#endif

#if defined(POLYSIMP_MALLOC) && defined(POLYSIMP_REALLOC) && defined(POLYSIMP_FREE)
/* all three given */
#elif !defined(POLYSIMP_MALLOC) && !defined(POLYSIMP_REALLOC) && !defined(POLYSIMP_FREE)
#define POLYSIMP_MALLOC(ctx, size) ((void)(ctx), malloc(size))
#define POLYSIMP_REALLOC(ctx, ptr, old_size, new_size) ((void)(ctx), (void)(old_size), realloc((ptr), (new_size)))
#define POLYSIMP_FREE(ctx, ptr, size) ((void)(ctx), (void)(size), free(ptr))
#else
#error "polysimp.h: define all of POLYSIMP_MALLOC, POLYSIMP_REALLOC and POLYSIMP_FREE, or none"
#endif
#ifndef POLYSIMP_ASSERT
#define POLYSIMP_ASSERT(x) assert(x)
#endif
#ifdef __FAST_MATH__
#error "polysimp.h: -ffast-math breaks the exact predicates and the eta bound; build without it"
#endif
#if DBL_MANT_DIG != 53
#error "polysimp.h needs IEEE-754 binary64 doubles"
#endif
#if defined(__clang__)
/* Contraction to FMA changes last bits and so determinism; GCC ignores this pragma and warns. */
#pragma STDC FP_CONTRACT OFF
#endif

#ifdef __cplusplus
#define PSIMP__CAST(T, x) (static_cast<T>(x))
#else
#define PSIMP__CAST(T, x) ((T)(x))
#endif

#if defined(__GNUC__) || defined(__clang__)
#define PSIMP__MAYBE_UNUSED __attribute__((unused))
#else
#define PSIMP__MAYBE_UNUSED
#endif

