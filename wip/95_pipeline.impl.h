/* =========================================================================
 * >>pipeline   psimp_reconstruct: the whole pipeline in one call          [impl]
 * =========================================================================
 * The stages run in order with one allocation context and one progress callback; the first
 * error stops the run and names its stage, except a simplification that fails for another
 * reason than memory or a cancel: the run goes on with the partition it left (report says so).
 * Every loop inside the stages is bounded (their own limits); the progress callback can cancel. */

PSIMP_API psimp_reconstruct_options psimp_reconstruct_options_default(void)
{
    psimp_reconstruct_options o;
    memset(&o, 0, sizeof o);
    o.planes = psimp_plane_options_default();
    o.segments = psimp_segment_options_default();
    o.kinetic = psimp_kinetic_options_default();
    o.simplify = psimp_simplify_options_default();
    o.lift = psimp_lift_options_default();
    return o;
}

PSIMP_API psimp_result psimp_lift_from_detection(const psimp_pointcloud *cloud, const psimp_planes *planes,
                                                 const psimp_segment_set *segments,
                                                 const psimp_partition *partition,
                                                 const psimp_lift_options *opt, psimp_mesh *out,
                                                 psimp_lift_report *report)
{
    psimp_lift_input in;
    psimp_plane3 *pl = NULL;
    size_t k, n = planes ? planes->plane_count : 0;
    void *ctx = opt ? opt->alloc_ctx : NULL;
    psimp_result r;
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = ctx;
    if (report) memset(report, 0, sizeof(*report));
    if (!cloud || !partition) return PSIMP_ERR_INVALID_ARGUMENT;
    if (planes && planes->labels && planes->point_count != cloud->count) return PSIMP_ERR_INVALID_ARGUMENT;
    if (n) {
        pl = PSIMP__CAST(psimp_plane3 *, psimp__alloc_array(ctx, n, sizeof(psimp_plane3)));
        if (!pl) return PSIMP_ERR_OUT_OF_MEMORY;
        for (k = 0; k < n; ++k) pl[k] = planes->planes[k].plane;
    }
    memset(&in, 0, sizeof in);
    in.partition = partition;
    in.point_count = cloud->count;
    in.xyz = cloud->xyz;
    in.point_planes = planes ? planes->labels : NULL;
    in.plane_count = n;
    in.planes = pl;
    if (segments && segments->facade_likelihood && segments->count == partition->segment_count)
        in.segment_facade = segments->facade_likelihood;
    r = psimp_lift(&in, opt, out, report);
    psimp__free(ctx, pl, n * sizeof(psimp_plane3));
    return r;
}

PSIMP_API double psimp_reconstruct_box_margin(const psimp_pointcloud *cloud, const psimp_segment_set *segments,
                                              double margin)
{
    double sb[4] = {1e300, 1e300, -1e300, -1e300}, cb[4] = {1e300, 1e300, -1e300, -1e300}, need = 0.0, diag;
    size_t i;
    if (margin > 0.0 || !cloud || !segments || !segments->count || !cloud->count || !cloud->xyz) return margin;
    for (i = 0; i < segments->count; ++i) {
        const psimp_segment2 *g = &segments->segments[i];
        if (g->x0 < sb[0]) sb[0] = g->x0;
        if (g->x1 < sb[0]) sb[0] = g->x1;
        if (g->y0 < sb[1]) sb[1] = g->y0;
        if (g->y1 < sb[1]) sb[1] = g->y1;
        if (g->x0 > sb[2]) sb[2] = g->x0;
        if (g->x1 > sb[2]) sb[2] = g->x1;
        if (g->y0 > sb[3]) sb[3] = g->y0;
        if (g->y1 > sb[3]) sb[3] = g->y1;
    }
    for (i = 0; i < cloud->count; ++i) {
        double x = cloud->xyz[3 * i], y = cloud->xyz[3 * i + 1];
        if (!psimp__isfinite(x) || !psimp__isfinite(y)) continue;
        if (x < cb[0]) cb[0] = x;
        if (y < cb[1]) cb[1] = y;
        if (x > cb[2]) cb[2] = x;
        if (y > cb[3]) cb[3] = y;
    }
    diag = sqrt((sb[2] - sb[0]) * (sb[2] - sb[0]) + (sb[3] - sb[1]) * (sb[3] - sb[1]));
    if (sb[0] - cb[0] > need) need = sb[0] - cb[0];
    if (sb[1] - cb[1] > need) need = sb[1] - cb[1];
    if (cb[2] - sb[2] > need) need = cb[2] - sb[2];
    if (cb[3] - sb[3] > need) need = cb[3] - sb[3];
    need += 0.01 * diag + 0.1;
    return need > 0.05 * diag ? need : 0.0;
}

static void psimp__pipeline_counts(const psimp_partition *p, size_t *lines, size_t *vertices, size_t *edges,
                                   size_t *faces)
{
    *lines = p->line_count;
    *vertices = p->vertex_count;
    *edges = psimp_partition_edge_count(p);
    *faces = p->face_count;
}

PSIMP_API psimp_result psimp_reconstruct(const psimp_pointcloud *cloud, const psimp_reconstruct_options *opt,
                                         psimp_mesh *out, psimp_reconstruct_report *report)
{
    psimp_reconstruct_options o = opt ? *opt : psimp_reconstruct_options_default();
    psimp_reconstruct_report rep;
    psimp_planes planes;
    psimp_segment_set segs;
    psimp_partition part;
    psimp_result r;
    size_t i;
    memset(&rep, 0, sizeof rep);
    memset(&planes, 0, sizeof planes);
    memset(&segs, 0, sizeof segs);
    memset(&part, 0, sizeof part);
    if (report) memset(report, 0, sizeof(*report));
    if (!out) return PSIMP_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof(*out));
    out->alloc_ctx = o.alloc_ctx;
    if (!cloud) return PSIMP_ERR_INVALID_ARGUMENT;
    o.planes.alloc_ctx = o.segments.alloc_ctx = o.kinetic.alloc_ctx = o.alloc_ctx;
    o.simplify.alloc_ctx = o.lift.alloc_ctx = o.alloc_ctx;
#define PSIMP__PIPE_PROGRESS(s) do { if (!(s).progress) { (s).progress = o.progress; (s).progress_user = o.progress_user; } } while (0)
    PSIMP__PIPE_PROGRESS(o.planes);
    PSIMP__PIPE_PROGRESS(o.segments);
    PSIMP__PIPE_PROGRESS(o.kinetic);
    PSIMP__PIPE_PROGRESS(o.simplify);
    PSIMP__PIPE_PROGRESS(o.lift);
#undef PSIMP__PIPE_PROGRESS
    rep.points = cloud->count;
    rep.failed_stage = "planes";
    if ((r = psimp_planes_detect(cloud, &o.planes, &planes)) != PSIMP_OK) goto done;
    rep.planes = planes.plane_count;
    for (i = 0; i < planes.point_count; ++i) rep.unassigned_points += planes.labels[i] < 0;
    rep.failed_stage = "segments";
    if ((r = psimp_segments_extract(cloud, &planes, &o.segments, &segs)) != PSIMP_OK) goto done;
    rep.segments = segs.count;
    rep.failed_stage = "kinetic";
    o.kinetic.box_margin = psimp_reconstruct_box_margin(cloud, &segs, o.kinetic.box_margin);
    if ((r = psimp_kinetic_partition(segs.segments, segs.count, &o.kinetic, &part, NULL)) != PSIMP_OK) goto done;
    psimp__pipeline_counts(&part, &rep.kinetic_lines, &rep.kinetic_vertices, &rep.kinetic_edges, &rep.kinetic_polygons);
    if (!o.no_simplify) {
        rep.failed_stage = "simplify";
        r = psimp_simplify(&part, &o.simplify, &rep.simplify);
        if (r == PSIMP_ERR_OUT_OF_MEMORY || r == PSIMP_ERR_CANCELLED) goto done;
        /* any other failure leaves a valid partition (or the input, untouched): lift that */
        rep.simplify_result = r;
        rep.simplified = r == PSIMP_OK;
        r = PSIMP_OK;
    }
    psimp__pipeline_counts(&part, &rep.lines_out, &rep.vertices_out, &rep.edges_out, &rep.polygons_out);
    rep.orthogonal_pairs = psimp_partition_count_orthogonal(&part, 1e-4);
    rep.failed_stage = "lift";
    if ((r = psimp_lift_from_detection(cloud, &planes, &segs, &part, &o.lift, out, &rep.lift)) != PSIMP_OK) goto done;
    rep.faces = out->face_count;
    rep.failed_stage = NULL;
done:
    psimp_partition_free(&part);
    psimp_segment_set_free(&segs);
    psimp_planes_free(&planes);
    if (r != PSIMP_OK) {
        psimp_mesh_free(out);
        memset(out, 0, sizeof(*out));
        out->alloc_ctx = o.alloc_ctx;
    }
    if (report) *report = rep;
    return r;
}
