/* =========================================================================
 * >>core   Results, allocation, growable arrays, stable sort              [impl]
 * ========================================================================= */

PSIMP_API const char *psimp_result_string(psimp_result r)
{
    switch (r) {
#define PSIMP__RESULT_CASE(name, value, text) case name: return text;
        PSIMP__RESULT_LIST(PSIMP__RESULT_CASE)
#undef PSIMP__RESULT_CASE
    default: break;
    }
    return "unknown result code";
}

PSIMP_API const char *psimp_version_string(void) { return "0.1.0"; }

/* Checked size arithmetic: returns 0 on overflow (then *out is SIZE_MAX). */
PSIMP__MAYBE_UNUSED static int psimp__size_mul(size_t a, size_t b, size_t *out)
{
    if (a != 0 && b > SIZE_MAX / a) { *out = SIZE_MAX; return 0; }
    *out = a * b;
    return 1;
}
PSIMP__MAYBE_UNUSED static int psimp__size_add(size_t a, size_t b, size_t *out)
{
    if (b > SIZE_MAX - a) { *out = SIZE_MAX; return 0; }
    *out = a + b;
    return 1;
}

PSIMP__MAYBE_UNUSED static void *psimp__alloc(void *ctx, size_t size)
{
    (void)ctx;
    return size ? POLYSIMP_MALLOC(ctx, size) : NULL;
}
PSIMP__MAYBE_UNUSED static void *psimp__realloc(void *ctx, void *ptr, size_t old_size, size_t new_size)
{
    (void)ctx;
    (void)old_size;
    if (!ptr) return psimp__alloc(ctx, new_size);
    return POLYSIMP_REALLOC(ctx, ptr, old_size, new_size);
}
PSIMP__MAYBE_UNUSED static void psimp__free(void *ctx, void *ptr, size_t size)
{
    (void)ctx;
    (void)size;
    if (ptr) POLYSIMP_FREE(ctx, ptr, size);
}
/* count * elem bytes, NULL on overflow or failure; zero count gives NULL (not an error). */
PSIMP__MAYBE_UNUSED static void *psimp__alloc_array(void *ctx, size_t count, size_t elem)
{
    size_t bytes;
    if (!psimp__size_mul(count, elem, &bytes)) return NULL;
    return psimp__alloc(ctx, bytes);
}
PSIMP__MAYBE_UNUSED static void *psimp__calloc_array(void *ctx, size_t count, size_t elem)
{
    size_t bytes;
    void *p;
    if (!psimp__size_mul(count, elem, &bytes)) return NULL;
    p = psimp__alloc(ctx, bytes);
    if (p) memset(p, 0, bytes);
    return p;
}
/* Grows *ptr (capacity *cap elements of `elem` bytes) to hold at least `need` elements, by
 * doubling. Returns PSIMP_OK, PSIMP_ERR_TOO_LARGE or PSIMP_ERR_OUT_OF_MEMORY (*ptr untouched). */
PSIMP__MAYBE_UNUSED static psimp_result psimp__grow(void *ctx, void **ptr, size_t *cap, size_t need, size_t elem)
{
    size_t new_cap, old_bytes, new_bytes;
    void *p;
    if (need <= *cap) return PSIMP_OK;
    new_cap = *cap ? *cap : 16;
    while (new_cap < need) {
        if (new_cap > SIZE_MAX / 2) { new_cap = need; break; }
        new_cap *= 2;
    }
    if (!psimp__size_mul(new_cap, elem, &new_bytes)) return PSIMP_ERR_TOO_LARGE;
    old_bytes = *cap * elem;
    p = psimp__realloc(ctx, *ptr, old_bytes, new_bytes);
    if (!p) return PSIMP_ERR_OUT_OF_MEMORY;
    *ptr = p;
    *cap = new_cap;
    return PSIMP_OK;
}
#define PSIMP__GROW(ctx, arr, cap, need) \
    psimp__grow((ctx), (void **)(void *)&(arr), &(cap), (need), sizeof(*(arr)))

/* Stable merge sort with a context, so orderings never depend on pointers or on qsort's
 * unspecified tie order (determinism). `scratch` must hold count * elem bytes. */
typedef int (*psimp__cmp_fn)(const void *a, const void *b, void *ctx);
static void psimp__msort_rec(unsigned char *a, unsigned char *tmp, size_t n, size_t elem,
                             psimp__cmp_fn cmp, void *ctx)
{
    size_t half, i, j, k;
    if (n < 2) return;
    if (n <= 12) { /* insertion sort for short runs */
        for (i = 1; i < n; ++i) {
            memcpy(tmp, a + i * elem, elem);
            j = i;
            while (j > 0 && cmp(a + (j - 1) * elem, tmp, ctx) > 0) {
                memcpy(a + j * elem, a + (j - 1) * elem, elem);
                --j;
            }
            memcpy(a + j * elem, tmp, elem);
        }
        return;
    }
    half = n / 2;
    psimp__msort_rec(a, tmp, half, elem, cmp, ctx);
    psimp__msort_rec(a + half * elem, tmp, n - half, elem, cmp, ctx);
    if (cmp(a + (half - 1) * elem, a + half * elem, ctx) <= 0) return;
    memcpy(tmp, a, n * elem);
    i = 0; j = half; k = 0;
    while (i < half && j < n) {
        if (cmp(tmp + j * elem, tmp + i * elem, ctx) < 0) memcpy(a + (k++) * elem, tmp + (j++) * elem, elem);
        else memcpy(a + (k++) * elem, tmp + (i++) * elem, elem);
    }
    while (i < half) memcpy(a + (k++) * elem, tmp + (i++) * elem, elem);
    while (j < n) memcpy(a + (k++) * elem, tmp + (j++) * elem, elem);
}
/* Sorts base[0..count) stably. Returns PSIMP_OK or PSIMP_ERR_OUT_OF_MEMORY (base unchanged). */
PSIMP__MAYBE_UNUSED static psimp_result psimp__sort(void *alloc_ctx, void *base, size_t count, size_t elem,
                                psimp__cmp_fn cmp, void *ctx)
{
    unsigned char *tmp;
    if (count < 2) return PSIMP_OK;
    tmp = PSIMP__CAST(unsigned char *, psimp__alloc_array(alloc_ctx, count, elem));
    if (!tmp) return PSIMP_ERR_OUT_OF_MEMORY;
    psimp__msort_rec(PSIMP__CAST(unsigned char *, base), tmp, count, elem, cmp, ctx);
    psimp__free(alloc_ctx, tmp, count * elem);
    return PSIMP_OK;
}

PSIMP__MAYBE_UNUSED static void psimp__diag_set(psimp_diag *diag, size_t line, size_t offset, const char *msg)
{
    size_t n;
    if (!diag) return;
    diag->line = line;
    diag->byte_offset = offset;
    n = strlen(msg);
    if (n >= sizeof(diag->message)) n = sizeof(diag->message) - 1;
    memcpy(diag->message, msg, n);
    diag->message[n] = '\0';
}

PSIMP__MAYBE_UNUSED static int psimp__isfinite(double x) { return x - x == 0.0; }

PSIMP_API void psimp_pointcloud_free(psimp_pointcloud *c)
{
    if (!c) return;
    psimp__free(c->alloc_ctx, c->xyz, c->count * 3 * sizeof(double));
    psimp__free(c->alloc_ctx, c->normals, c->count * 3 * sizeof(double));
    psimp__free(c->alloc_ctx, c->labels, c->count * sizeof(int32_t));
    psimp__free(c->alloc_ctx, c->classification, c->count);
    c->xyz = NULL; c->normals = NULL; c->labels = NULL; c->classification = NULL;
    c->count = 0;
}

PSIMP_API void psimp_mesh_free(psimp_mesh *m)
{
    if (!m) return;
    psimp__free(m->alloc_ctx, m->positions, m->vertex_count * 3 * sizeof(double));
    psimp__free(m->alloc_ctx, m->face_indices,
                m->face_offsets ? m->face_offsets[m->face_count] * sizeof(psimp_index) : 0);
    psimp__free(m->alloc_ctx, m->face_offsets, (m->face_count + 1) * sizeof(psimp_index));
    psimp__free(m->alloc_ctx, m->face_group, m->face_count * sizeof(psimp_index));
    psimp__free(m->alloc_ctx, m->groups, m->group_count * sizeof(psimp_mesh_group));
    m->positions = NULL; m->face_indices = NULL; m->face_offsets = NULL;
    m->face_group = NULL; m->groups = NULL;
    m->vertex_count = m->face_count = m->group_count = 0;
}
