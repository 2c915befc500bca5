/* =========================================================================
 * >>io   PLY, OBJ, XYZ, LAS readers and writers; segment text files    [api]
 * =========================================================================
 * Readers turn files (or memory buffers) into psimp_pointcloud / psimp_mesh / segment arrays;
 * writers do the reverse. Promises: bad input never crashes and is an error code with the text
 * line (diag->line) or byte offset (diag->byte_offset) and a message in diag; no allocation is
 * larger than the input can justify (header counts are capped by the bytes that remain);
 * non-finite point coordinates are skipped and counted in diag->skipped. Binary doubles round-trip
 * bit-exactly, ASCII uses %.17g. Text numbers are parsed independently of the C locale.
 * Writers need stdio (absent under POLYSIMP_NO_STDIO); the memory readers stay. */

/* ---- segment text files: one segment "x0 y0 x1 y1" per line ---- */

/* Parses the segment text format: one segment "x0 y0 x1 y1" per line (world units, metres);
 * blank lines and '#' comments (whole-line or after the numbers) are allowed; '\n' or "\r\n" ends
 * a line; lines may be of any length. Returns PSIMP_OK (0 segments for empty text),
 * PSIMP_ERR_PARSE (too few / too many numbers, garbage) or PSIMP_ERR_NONFINITE (NaN, inf or a
 * number that overflows a double), with diag->line the 1-based line and a message naming it.
 * text: need not be NUL-terminated; may be NULL when length is 0. alloc_ctx: allocator context.
 * out_segments: set to an array of *out_count segments (NULL when 0), free it with
 * psimp_segments_free_array; on failure set to NULL and *out_count to 0. diag: may be NULL. */
PSIMP_API psimp_result psimp_segments_parse_text(const char *text, size_t length, void *alloc_ctx,
                                                 psimp_segment2 **out_segments, size_t *out_count,
                                                 psimp_diag *diag);
/* Frees an array returned by the segment readers (NULL is fine). count: as returned. */
PSIMP_API void psimp_segments_free_array(void *alloc_ctx, psimp_segment2 *segments, size_t count);

/* ---- point clouds and meshes ---- */

/* File formats; AUTO sniffs the content: "ply", "LASF", a first statement that starts with a
 * letter (OBJ: v, f, g, mtllib, ...), else XYZ. */
typedef enum psimp_file_format {
    PSIMP_FORMAT_AUTO = 0,
    PSIMP_FORMAT_PLY = 1,
    PSIMP_FORMAT_OBJ = 2,
    PSIMP_FORMAT_XYZ = 3,
    PSIMP_FORMAT_LAS = 4
} psimp_file_format;

/* Options of the point-cloud readers. Zeroed fields mean: no label, keep every LAS class. */
typedef struct psimp_read_options {
    const char *label_property;   /* integer vertex property read into cloud->labels, e.g.
                                     "segment_index" (PLY only); NULL = none. When given and the
                                     file lacks it the reader returns PSIMP_ERR_NOT_FOUND. */
    uint32_t las_drop_classes[8]; /* LAS: bit (c & 31) of word (c >> 5) set drops the points of
                                     classification c (0..255); all zero keeps every point.
                                     See psimp_read_options_drop_las_class. */
    void *alloc_ctx;              /* passed to POLYSIMP_MALLOC/REALLOC/FREE */
} psimp_read_options;

/* Defaults: no label property, keep all classes, alloc_ctx NULL. */
PSIMP_API psimp_read_options psimp_read_options_default(void);
/* Marks LAS classification `cls` (0..255) to be dropped, e.g. 7 (low noise) or 2 (ground). */
PSIMP_API void psimp_read_options_drop_las_class(psimp_read_options *opt, unsigned cls);

/* Reads a point cloud from memory. format: PSIMP_FORMAT_* (AUTO sniffs).
 * PLY (ascii, binary little / big endian, every scalar type and alias, lists, extra elements):
 *   vertex x, y, z (+ nx, ny, nz when all three exist, + opt->label_property, converted to int32).
 * OBJ: `v` lines (a 4th coordinate or colours after x y z are ignored); other statements ignored.
 * XYZ: numbers separated by blanks, ',' or ';', '#' comments; the first data line fixes the
 *   column count (at least 3; exactly 6 means x y z nx ny nz; other counts keep x y z only) and a
 *   line with another count is PSIMP_ERR_PARSE. Empty text is 0 points.
 * LAS 1.0-1.4, point formats 0-10, uncompressed: scaled x, y, z and classification (formats 0-5:
 *   low 5 bits of byte 15; 6-10: byte 16) in cloud->classification; opt->las_drop_classes
 *   filters. LAZ (compressed) is PSIMP_ERR_UNSUPPORTED.
 * Points with a NaN or infinite coordinate are skipped, counted in diag->skipped and reported in
 * diag->message (the call still returns PSIMP_OK). Empty PLY or LAS input is PSIMP_ERR_PARSE.
 * opt: may be NULL (defaults). out: zeroed on failure; free with psimp_pointcloud_free.
 * diag: may be NULL. data need not be NUL-terminated. */
PSIMP_API psimp_result psimp_pointcloud_read_memory(const void *data, size_t size,
                                                    psimp_file_format format,
                                                    const psimp_read_options *opt,
                                                    psimp_pointcloud *out, psimp_diag *diag);
/* Reads a polygon mesh from memory: PLY (vertex x, y, z and face lists `vertex_indices` or
 * `vertex_index`) or OBJ (`v`, `f` in the forms i, i/t, i/t/n, i//n, negative indices relative,
 * `g` groups into mesh->groups and mesh->face_group). Faces with fewer than 3 vertices are
 * dropped and counted in diag->skipped; a non-finite vertex is PSIMP_ERR_NONFINITE (dropping it
 * would renumber the faces); an index out of range is PSIMP_ERR_PARSE.
 * out: zeroed on failure; free with psimp_mesh_free. diag: may be NULL. */
PSIMP_API psimp_result psimp_mesh_read_memory(const void *data, size_t size, psimp_file_format format,
                                              void *alloc_ctx, psimp_mesh *out, psimp_diag *diag);

#ifndef POLYSIMP_NO_STDIO
/* Reads a segment text file (see psimp_segments_parse_text); a missing file is PSIMP_ERR_IO. */
PSIMP_API psimp_result psimp_segments_load_text(const char *path, void *alloc_ctx,
                                                psimp_segment2 **out_segments, size_t *out_count,
                                                psimp_diag *diag);
/* Writes one segment per line with %.17g, so that reading it back gives the same doubles.
 * Returns PSIMP_ERR_NONFINITE (diag->byte_offset = segment index) for a NaN or infinite value,
 * PSIMP_ERR_IO when the file cannot be written. segments may be NULL when count is 0. */
PSIMP_API psimp_result psimp_segments_save_text(const char *path, const psimp_segment2 *segments,
                                                size_t count, psimp_diag *diag);

/* Reads a point cloud, choosing the reader by extension (.ply .obj .xyz .txt .las,
 * case-insensitive); .laz is PSIMP_ERR_UNSUPPORTED; other extensions sniff the content.
 * Large binary files are read in chunks (peak memory is the cloud plus about 1 MiB).
 * See psimp_pointcloud_read_memory for the rest. */
PSIMP_API psimp_result psimp_pointcloud_load(const char *path, const psimp_read_options *opt,
                                             psimp_pointcloud *out, psimp_diag *diag);
/* Writes the cloud as PLY (binary little endian, or ASCII with %.17g when ascii != 0): double
 * x y z, double nx ny nz when cloud->normals, uchar red green blue when rgb, int label when
 * cloud->labels, uchar classification when cloud->classification.
 * rgb: 3 * cloud->count bytes, may be NULL. */
PSIMP_API psimp_result psimp_pointcloud_save_ply(const char *path, const psimp_pointcloud *cloud,
                                                 const uint8_t *rgb, int ascii, psimp_diag *diag);
/* Reads a mesh by extension (.ply or .obj; others sniff). See psimp_mesh_read_memory. */
PSIMP_API psimp_result psimp_mesh_load(const char *path, void *alloc_ctx, psimp_mesh *out,
                                       psimp_diag *diag);
/* Writes a mesh by extension: .obj (vertices with %.17g, a `g` line each time the group of the
 * faces changes when mesh->face_group is set) or .ply (double x y z and a face list
 * `vertex_indices`; binary little endian, ASCII when ascii_ply != 0). Other extensions:
 * PSIMP_ERR_UNSUPPORTED. A face index out of range is PSIMP_ERR_INVALID_ARGUMENT. */
PSIMP_API psimp_result psimp_mesh_save(const char *path, const psimp_mesh *mesh, int ascii_ply,
                                       psimp_diag *diag);
#endif
