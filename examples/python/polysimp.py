"""polysimp: Python binding of polysimp.h (ctypes over build/libpolysimp.so, NumPy in and out).

    import polysimp
    cloud = polysimp.read_points("town.las")               # PLY, LAS, LAZ, XYZ, OBJ
    mesh, report = polysimp.reconstruct(cloud, lift={"mu": 0.8})
    print(mesh.check()["valid"], report["lift"]["buildings"])
    mesh.save("town.obj"); mesh.save_cityjson("town.city.json")

The stages one by one: detect_planes, extract_segments, kinetic_partition, simplify, lift,
lift_label; the pieces: ground_filter, point_roles, estimate_normals, read_mesh, write_points.

Options are keyword arguments named as the fields of the header's *_options structs; their
defaults are the header's, read from the C *_options_default() functions (see defaults()).
Nested option structs take dicts (reconstruct(cloud, planes={"k": 12}, no_simplify=True)); class
sets take lists of class numbers (classes={"ground_classes": [2, 8]}). An unknown keyword is a
TypeError naming it. Every failure is a polysimp.Error carrying the result code, the header's
result string and the diag message.

Everything the C side allocates is copied into NumPy arrays and freed at once with its *_free:
the Python objects hold NumPy arrays only. The library is found next to this file's build
(../../build/libpolysimp.so, made by `make python`); the environment variable POLYSIMP_LIB
names another one.
"""
import ctypes as C
import os

import numpy as np

__all__ = [
    "Error", "PointCloud", "Planes", "SegmentSet", "Partition", "Mesh", "Labelling",
    "read_points", "read_points_memory", "read_mesh", "write_points", "estimate_normals",
    "detect_planes", "ground_filter", "point_roles", "extract_segments", "kinetic_partition",
    "simplify", "lift", "lift_label", "reconstruct", "reconstruct_epsilon",
    "reconstruct_box_margin", "tile_reconstruct", "cityjsonseq_header", "tile_overlap", "check_mesh", "write_mesh",
    "write_cityjson", "cityjson", "defaults", "version", "NONE",
]

NONE = 0xFFFFFFFF  # PSIMP_NONE: "no element" in index arrays

# ---------------------------------------------------------------------------------------------
# ctypes mirrors of the header's structs (polysimp.h, [api] parts). Each is checked against the
# C sizeof at import (psimp_py_sizeof_<name> in libpolysimp.c).
# ---------------------------------------------------------------------------------------------
_sz, _d, _i, _u32, _i32, _u8, _vp = C.c_size_t, C.c_double, C.c_int, C.c_uint32, C.c_int32, C.c_uint8, C.c_void_p
_P = C.POINTER
_CLASS_SET = _u32 * 8
PROGRESS_FN = C.CFUNCTYPE(C.c_int, C.c_void_p, C.c_char_p, C.c_double)
_WRITE_FN = C.CFUNCTYPE(C.c_int, C.c_void_p, C.c_void_p, C.c_size_t)
_SIMPLIFY_CB = C.CFUNCTYPE(C.c_int, C.c_void_p, C.c_int, C.c_double, C.c_size_t, C.c_size_t, C.c_size_t, C.c_void_p)


class _S(C.Structure):
    pass


def _struct(name, fields):
    return type(name, (_S,), {"_fields_": fields})


Diag = _struct("Diag", [("line", _sz), ("byte_offset", _sz), ("skipped", _sz), ("message", C.c_char * 256)])
CPointCloud = _struct("CPointCloud", [
    ("count", _sz), ("xyz", _P(_d)), ("normals", _P(_d)), ("labels", _P(_i32)), ("classification", _P(_u8)),
    ("alloc_ctx", _vp), ("returns", _P(_u8)), ("unit_metres", _d), ("z_unit_metres", _d)])
MeshGroup = _struct("MeshGroup", [("name", C.c_char * 64), ("kind", _i), ("building", _u32)])
CMesh = _struct("CMesh", [
    ("vertex_count", _sz), ("positions", _P(_d)), ("face_count", _sz), ("face_offsets", _P(_u32)),
    ("face_indices", _P(_u32)), ("face_group", _P(_u32)), ("group_count", _sz), ("groups", _P(MeshGroup)),
    ("alloc_ctx", _vp)])
Frame = _struct("Frame", [("cx", _d), ("cy", _d), ("scale", _d)])
Segment2 = _struct("Segment2", [("x0", _d), ("y0", _d), ("x1", _d), ("y1", _d)])
Line2 = _struct("Line2", [("a", _d), ("b", _d), ("c", _d)])
Plane3 = _struct("Plane3", [("nx", _d), ("ny", _d), ("nz", _d), ("d", _d)])
PartitionLine = _struct("PartitionLine", [
    ("line", Line2), ("fidelity", _d * 6), ("segment_first", _u32), ("segment_count", _u32), ("is_boundary", _i)])
PartitionVertex = _struct("PartitionVertex", [("x", _d), ("y", _d), ("line0", _u32), ("line1", _u32)])
PartitionHalfedge = _struct("PartitionHalfedge", [("origin", _u32), ("line", _u32), ("twin", _u32), ("face", _u32)])
PartitionFace = _struct("PartitionFace", [("first", _u32), ("count", _u32)])
CPartition = _struct("CPartition", [
    ("frame", Frame), ("box", _d * 4), ("line_count", _sz), ("vertex_count", _sz), ("halfedge_count", _sz),
    ("face_count", _sz), ("lines", _P(PartitionLine)), ("vertices", _P(PartitionVertex)),
    ("halfedges", _P(PartitionHalfedge)), ("faces", _P(PartitionFace)), ("segment_count", _sz),
    ("segments", _P(Segment2)), ("line_segment_count", _sz), ("line_segments", _P(_u32)), ("alloc_ctx", _vp)])
KineticOptions = _struct("KineticOptions", [
    ("crossings", _i), ("crossing_time_threshold", _d), ("box_margin", _d), ("speeds", _P(_d)), ("alloc_ctx", _vp),
    ("progress", PROGRESS_FN), ("progress_user", _vp), ("time_budget", _d)])
SimplifyOptions = _struct("SimplifyOptions", [
    ("lambda1", _d), ("lambda2", _d), ("epsilon", _d), ("alpha_max", _d), ("l_min", _d), ("alpha0", _d), ("r", _d),
    ("alpha_min", _d), ("d_p", _d), ("d_l", _d), ("max_rounds", _i), ("alloc_ctx", _vp), ("callback", _SIMPLIFY_CB),
    ("callback_user", _vp), ("progress", PROGRESS_FN), ("progress_user", _vp), ("time_budget", _d)])
SimplifyStats = _struct("SimplifyStats", [
    ("lines_in", _sz), ("lines_out", _sz), ("vertices_in", _sz), ("vertices_out", _sz), ("faces_in", _sz),
    ("faces_out", _sz), ("iterations", _i), ("gradient_steps", _sz), ("line_merges", _sz), ("point_merges", _sz),
    ("point_removals", _sz), ("energy_before", _d), ("energy_after", _d), ("rejected_lines", _sz),
    ("rejected_rounds", _i), ("squared_lines", _sz), ("undone_rounds", _i)])
ReadOptions = _struct("ReadOptions", [("label_property", C.c_char_p), ("las_drop_classes", _CLASS_SET), ("alloc_ctx", _vp)])
DetectedPlane = _struct("DetectedPlane", [
    ("plane", Plane3), ("inlier_count", _sz), ("rms", _d), ("kind", _i), ("centroid", _d * 3)])
CPlanes = _struct("CPlanes", [
    ("plane_count", _sz), ("planes", _P(DetectedPlane)), ("point_count", _sz), ("labels", _P(_i32)),
    ("adjacency_count", _sz), ("adjacency", _P(_u32)), ("alloc_ctx", _vp), ("spacing", _d), ("noise", _d),
    ("distance_threshold", _d), ("facade_noise", _d), ("facade_distance_threshold", _d)])
PlaneOptions = _struct("PlaneOptions", [
    ("distance_threshold", _d), ("normal_threshold", _d), ("min_region_size", _sz), ("k", _i), ("spacing", _d),
    ("noise", _d), ("normals", _i), ("orientation", _i), ("horizontal_angle", _d), ("vertical_angle", _d),
    ("min_adjacency", _sz), ("merge_angle", _d), ("no_merge", _i), ("alloc_ctx", _vp), ("progress", PROGRESS_FN),
    ("progress_user", _vp), ("time_budget", _d)])
GroundOptions = _struct("GroundOptions", [
    ("cell", _d), ("max_window", _d), ("slope", _d), ("elevation_threshold", _d), ("elevation_scale", _d),
    ("alloc_ctx", _vp), ("progress", PROGRESS_FN), ("progress_user", _vp)])
CTerrain = _struct("CTerrain", [
    ("x0", _d), ("y0", _d), ("cell", _d), ("nx", _sz), ("ny", _sz), ("z", _P(_d)), ("support", _P(_u8)),
    ("covered", _P(_u8)), ("rms", _d), ("alloc_ctx", _vp)])
CSegmentSet = _struct("CSegmentSet", [
    ("count", _sz), ("segments", _P(Segment2)), ("provenance", _P(_i)), ("facade_likelihood", _P(_d)),
    ("planes", _P(_u32)), ("alloc_ctx", _vp)])
SegmentOptions = _struct("SegmentOptions", [
    ("support_distance", _d), ("gap", _d), ("min_length", _d), ("parallel_angle", _d), ("boundary_cell", _d),
    ("boundary_tolerance", _d), ("step_height", _d), ("spacing", _d), ("no_boundaries", _i),
    ("data_edges", _i), ("no_regularize", _i),
    ("snap_angle", _d), ("buildings_known", _i), ("min_outline_points", _sz), ("footprints", _P(Segment2)),
    ("footprint_count", _sz), ("alloc_ctx", _vp), ("progress", PROGRESS_FN), ("progress_user", _vp)])
CFootprints = _struct("CFootprints", [
    ("feature_count", _sz), ("polygon_count", _sz), ("ring_count", _sz), ("point_count", _sz),
    ("points", _vp), ("ring_offsets", _P(_sz)), ("polygon_offsets", _P(_sz)), ("feature_offsets", _P(_sz)),
    ("ids", _P(C.c_char_p)), ("properties", _P(C.c_char_p)), ("id_given", _P(_u8)), ("text", _vp),
    ("text_size", _sz), ("alloc_ctx", _vp)])
LiftOptions = _struct("LiftOptions", [
    ("epsilon_z", _d), ("mu", _d), ("facade_floor", _d), ("vertical_nz", _d), ("min_inliers", _sz),
    ("ground_mode", _i), ("ground_z", _d), ("ground_cell", _d), ("snap_z", _d), ("no_ground", _i),
    ("no_bottoms", _i), ("max_cycles", _i), ("pairwise_cap", _d), ("alloc_ctx", _vp), ("progress", PROGRESS_FN),
    ("progress_user", _vp), ("no_refit", _i), ("footprints", _P(CFootprints)), ("time_budget", _d),
    ("no_peaks", _i), ("no_cut_walls", _i)])
LiftInput = _struct("LiftInput", [
    ("partition", _P(CPartition)), ("point_count", _sz), ("xyz", _P(_d)), ("point_planes", _P(_i32)),
    ("plane_count", _sz), ("planes", _P(Plane3)), ("segment_facade", _P(_d)), ("terrain", _P(CTerrain)),
    ("point_spacing", _d), ("face_building", _P(_u32)), ("building_count", _sz), ("plane_flags", _P(C.c_ubyte)),
    ("cover_count", _sz), ("cover_xyz", _P(_d))])
CLiftLabelling = _struct("CLiftLabelling", [
    ("face_count", _sz), ("face_label", _P(_u32)), ("face_building", _P(_u32)), ("face_points", _P(_sz)),
    ("label_count", _sz), ("label_abc", _P(_d)), ("label_usable", _P(_u8)), ("origin_x", _d), ("origin_y", _d),
    ("building_count", _sz), ("assigned_points", _sz), ("unassigned_points", _sz), ("candidate_entries", _sz),
    ("usable_labels", _sz), ("energy_before", _d), ("energy_after", _d), ("alloc_ctx", _vp),
    ("building_floor", _P(_d))])
LiftReport = _struct("LiftReport", [
    ("cells", _sz), ("labels", _sz), ("labels_used", _sz), ("buildings", _sz), ("roof_faces", _sz),
    ("wall_faces", _sz), ("ground_faces", _sz), ("faces", _sz), ("vertices", _sz), ("assigned_points", _sz),
    ("unassigned_points", _sz), ("energy_before", _d), ("energy_after", _d), ("fallback_regions", _sz),
    ("note", C.c_char * 128), ("valid_solids", _sz), ("peak_roofs", _sz)])
MeshCheckOptions = _struct("MeshCheckOptions", [
    ("planarity_tolerance", _d), ("area_tolerance", _d), ("require_closed", _i), ("single_shell", _i),
    ("alloc_ctx", _vp)])
MeshProblem = _struct("MeshProblem", [("kind", _i), ("face", _u32), ("v0", _u32), ("v1", _u32), ("value", _d)])
MeshCheckReport = _struct("MeshCheckReport", [
    ("faces", _sz), ("vertices", _sz), ("edges", _sz), ("index_errors", _sz), ("degenerate_faces", _sz),
    ("nonplanar_faces", _sz), ("self_intersecting_faces", _sz), ("orientation_errors", _sz),
    ("boundary_edges", _sz), ("nonmanifold_edges", _sz), ("shells", _sz), ("closed_shells", _sz),
    ("inverted_shells", _sz), ("max_planarity_error", _d), ("problem_count", _sz), ("problems", MeshProblem * 8),
    ("valid", _i), ("valid_shells", _sz)])
CityjsonOptions = _struct("CityjsonOptions", [
    ("decimals", _i), ("reference_system", C.c_char_p), ("id_prefix", C.c_char_p), ("alloc_ctx", _vp),
    ("building_info_count", _sz), ("building_names", _P(C.c_char_p)), ("building_attributes", _P(C.c_char_p))])
ClassOptions = _struct("ClassOptions", [
    ("no_classes", _i), ("ground_classes", _CLASS_SET), ("building_classes", _CLASS_SET),
    ("ignore_classes", _CLASS_SET), ("min_height", _d), ("vegetation_returns", _d), ("vegetation_planarity", _d),
    ("vegetation_coherence", _d), ("k", _i), ("terrain_cell", _d), ("ground", GroundOptions), ("alloc_ctx", _vp), ("progress", PROGRESS_FN),
    ("progress_user", _vp)])
CPointRoles = _struct("CPointRoles", [
    ("count", _sz), ("role", _P(_u8)), ("terrain", CTerrain), ("ground_source", _i), ("building_source", _i),
    ("ground", _sz), ("building", _sz), ("other", _sz), ("ignored", _sz), ("vegetation", _sz),
    ("ground_rejected", _sz), ("classes_present", _CLASS_SET), ("alloc_ctx", _vp)])
PlaneRejectOptions = _struct("PlaneRejectOptions", [("min_area", _d), ("max_rms", _d), ("max_multi", _d), ("alloc_ctx", _vp),
    ("no_spires", _i), ("canopy_share", _d), ("canopy_drop", _d)])
ReconstructOptions = _struct("ReconstructOptions", [
    ("planes", PlaneOptions), ("segments", SegmentOptions), ("kinetic", KineticOptions), ("no_simplify", _i),
    ("simplify", SimplifyOptions), ("lift", LiftOptions), ("alloc_ctx", _vp), ("progress", PROGRESS_FN),
    ("progress_user", _vp), ("classes", ClassOptions), ("reject", PlaneRejectOptions), ("no_roles", _i),
    ("footprints", _P(CFootprints)), ("time_budget", _d), ("unit_metres", _d),
    ("on_stage", _vp), ("on_stage_user", _vp)])  # the stage callback: not used from Python
ReconstructReport = _struct("ReconstructReport", [
    ("points", _sz), ("planes", _sz), ("unassigned_points", _sz), ("segments", _sz), ("kinetic_lines", _sz),
    ("kinetic_vertices", _sz), ("kinetic_edges", _sz), ("kinetic_polygons", _sz), ("simplified", _i),
    ("simplify", SimplifyStats), ("lines_out", _sz), ("vertices_out", _sz), ("edges_out", _sz),
    ("polygons_out", _sz), ("orthogonal_pairs", _sz), ("lift", LiftReport), ("faces", _sz),
    ("failed_stage", C.c_char_p), ("simplify_result", _i), ("ground_points", _sz), ("building_points", _sz),
    ("other_points", _sz), ("ignored_points", _sz), ("vegetation_points", _sz), ("absorbed_points", _sz),
    ("ground_source", _i), ("building_source", _i), ("planes_rejected", _sz), ("diag", Diag)])
TileOptions = _struct("TileOptions", [
    ("size", _d), ("overlap", _d), ("max_building_size", _d), ("cell", _d), ("pad", _d), ("min_points", _sz),
    ("translate", _d * 3), ("cityjson", CityjsonOptions), ("reconstruct", ReconstructOptions), ("alloc_ctx", _vp),
    ("progress", PROGRESS_FN), ("progress_user", _vp)])
TileReport = _struct("TileReport", [
    ("points", _sz), ("components", _sz), ("owned", _sz), ("small", _sz), ("cut", _sz), ("empty", _sz),
    ("features", _sz), ("crop_points_max", _sz), ("building_source", _i), ("failed_stage", C.c_char_p),
    ("diag", Diag)])

# struct -> the name of its psimp_py_sizeof_ function
_MIRRORED = {
    Diag: "diag", CPointCloud: "pointcloud", MeshGroup: "mesh_group", CMesh: "mesh", Frame: "frame",
    Segment2: "segment2", Plane3: "plane3", PartitionLine: "partition_line", PartitionVertex: "partition_vertex",
    PartitionHalfedge: "partition_halfedge", PartitionFace: "partition_face", CPartition: "partition",
    KineticOptions: "kinetic_options", SimplifyOptions: "simplify_options", SimplifyStats: "simplify_stats",
    ReadOptions: "read_options", DetectedPlane: "detected_plane", CPlanes: "planes", PlaneOptions: "plane_options",
    GroundOptions: "ground_options", CSegmentSet: "segment_set", SegmentOptions: "segment_options",
    LiftOptions: "lift_options", LiftInput: "lift_input", CLiftLabelling: "lift_labelling",
    LiftReport: "lift_report", CTerrain: "terrain", MeshCheckOptions: "mesh_check_options",
    MeshProblem: "mesh_problem", MeshCheckReport: "mesh_check_report", CityjsonOptions: "cityjson_options",
    ClassOptions: "class_options", CPointRoles: "point_roles", PlaneRejectOptions: "plane_reject_options",
    CFootprints: "footprints", ReconstructOptions: "reconstruct_options", ReconstructReport: "reconstruct_report",
    TileOptions: "tile_options", TileReport: "tile_report",
}

# ---------------------------------------------------------------------------------------------
# The library
# ---------------------------------------------------------------------------------------------


def _library_path():
    env = os.environ.get("POLYSIMP_LIB")
    if env:
        return env
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.join(here, "..", "..", "build", "libpolysimp.so")


def _load():
    path = _library_path()
    try:
        lib = C.CDLL(path)
    except OSError as e:
        raise ImportError("polysimp: cannot load %s (%s); build it with `make python` or set POLYSIMP_LIB" % (path, e))
    for st, name in _MIRRORED.items():
        try:
            fn = getattr(lib, "psimp_py_sizeof_" + name)
        except AttributeError:
            raise ImportError("polysimp: %s lacks psimp_py_sizeof_%s; rebuild it with `make python`" % (path, name))
        fn.restype = C.c_size_t
        fn.argtypes = []
        c_size, py_size = fn(), C.sizeof(st)
        if c_size != py_size:
            raise ImportError("polysimp: struct psimp_%s is %d bytes in %s but %d in polysimp.py: the header changed, "
                              "update the ctypes mirror" % (name, c_size, path, py_size))
    return lib


_lib = _load()

_R = C.c_int  # psimp_result


def _fn(name, restype, *argtypes):
    f = getattr(_lib, name)
    f.restype = restype
    f.argtypes = list(argtypes)
    return f


_fn("psimp_result_string", C.c_char_p, _R)
_fn("psimp_version_string", C.c_char_p)
_fn("psimp_pointcloud_free", None, _P(CPointCloud))
_fn("psimp_mesh_free", None, _P(CMesh))
_fn("psimp_partition_free", None, _P(CPartition))
_fn("psimp_partition_copy", _R, _P(CPartition), _P(CPartition))
_fn("psimp_partition_edge_count", _sz, _P(CPartition))
_fn("psimp_partition_face_area", _d, _P(CPartition), _u32)
_fn("psimp_partition_count_orthogonal", _sz, _P(CPartition), _d)
_fn("psimp_partition_edges_world", _R, _P(CPartition), _P(_P(Segment2)), _P(_sz))
_fn("psimp_partition_free_array", None, _P(CPartition), _vp, _sz)
_fn("psimp_partition_to_mesh", _R, _P(CPartition), _d, _P(CMesh))
_fn("psimp_partition_check", _R, _P(CPartition), _d, _P(Diag))
_fn("psimp_kinetic_options_default", KineticOptions)
_fn("psimp_kinetic_partition", _R, _P(Segment2), _sz, _P(KineticOptions), _P(CPartition), _P(Diag))
_fn("psimp_simplify_options_default", SimplifyOptions)
_fn("psimp_simplify", _R, _P(CPartition), _P(SimplifyOptions), _P(SimplifyStats))
_fn("psimp_read_options_default", ReadOptions)
_fn("psimp_pointcloud_read_memory", _R, C.c_void_p, _sz, _i, _P(ReadOptions), _P(CPointCloud), _P(Diag))
_fn("psimp_pointcloud_load", _R, C.c_char_p, _P(ReadOptions), _P(CPointCloud), _P(Diag))
_fn("psimp_pointcloud_save_ply", _R, C.c_char_p, _P(CPointCloud), _P(_u8), _i, _P(Diag))
_fn("psimp_mesh_load", _R, C.c_char_p, _vp, _P(CMesh), _P(Diag))
_fn("psimp_mesh_save", _R, C.c_char_p, _P(CMesh), _i, _P(Diag))
_fn("psimp_footprints_load", _R, C.c_char_p, _vp, _P(CFootprints), _P(Diag))
_fn("psimp_footprints_free", None, _P(CFootprints))
_fn("psimp_footprints_segments", _R, _P(CFootprints), _vp, _P(_P(Segment2)), _P(_sz))
_fn("psimp_segments_free_array", None, _vp, _P(Segment2), _sz)
_fn("psimp_pointcloud_estimate_normals", _R, _P(CPointCloud), _i, _i, _vp, _P(_d), _P(_d))
_fn("psimp_plane_options_default", PlaneOptions)
_fn("psimp_planes_detect", _R, _P(CPointCloud), _P(PlaneOptions), _P(CPlanes))
_fn("psimp_planes_free", None, _P(CPlanes))
_fn("psimp_ground_options_default", GroundOptions)
_fn("psimp_ground_filter", _R, _P(CPointCloud), _P(GroundOptions), _P(_u8))
_fn("psimp_segment_options_default", SegmentOptions)
_fn("psimp_segments_extract", _R, _P(CPointCloud), _P(CPlanes), _P(SegmentOptions), _P(CSegmentSet))
_fn("psimp_segment_set_free", None, _P(CSegmentSet))
_fn("psimp_lift_options_default", LiftOptions)
_fn("psimp_lift_label", _R, _P(LiftInput), _P(LiftOptions), _P(CLiftLabelling))
_fn("psimp_lift_labelling_free", None, _P(CLiftLabelling))
_fn("psimp_lift_from_detection", _R, _P(CPointCloud), _P(CPlanes), _P(CSegmentSet), _P(CPartition),
    _P(LiftOptions), _P(CMesh), _P(LiftReport))
_fn("psimp_mesh_check_options_default", MeshCheckOptions)
_fn("psimp_mesh_check", _R, _P(CMesh), _P(MeshCheckOptions), _P(MeshCheckReport))
_fn("psimp_cityjson_options_default", CityjsonOptions)
_fn("psimp_cityjson_write", _R, _P(CMesh), _P(CityjsonOptions), _WRITE_FN, _vp)
_fn("psimp_cityjson_save", _R, C.c_char_p, _P(CMesh), _P(CityjsonOptions))
_fn("psimp_class_options_default", ClassOptions)
_fn("psimp_point_roles_compute", _R, _P(CPointCloud), _P(ClassOptions), _P(CPointRoles))
_fn("psimp_point_roles_free", None, _P(CPointRoles))
_fn("psimp_reconstruct_options_default", ReconstructOptions)
_fn("psimp_reconstruct", _R, _P(CPointCloud), _P(ReconstructOptions), _P(CMesh), _P(ReconstructReport))
_fn("psimp_reconstruct_epsilon", _d, _P(CPlanes), _d)
_fn("psimp_reconstruct_box_margin", _d, _P(CPointCloud), _P(CSegmentSet), _d)
_fn("psimp_tile_options_default", TileOptions)
_fn("psimp_tile_overlap", _d, _P(TileOptions))
_fn("psimp_tile_reconstruct", _R, _P(CPointCloud), _d, _d, _d, _d, _P(TileOptions), _WRITE_FN, _vp, _P(TileReport))
_fn("psimp_cityjsonseq_header_write", _R, _P(TileOptions), _WRITE_FN, _vp)


def version():
    """The header's version, "MAJOR.MINOR.PATCH"."""
    return _lib.psimp_version_string().decode()


# ---------------------------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------------------------
RESULT_NAMES = {
    0: "PSIMP_OK", -1: "PSIMP_ERR_INVALID_ARGUMENT", -2: "PSIMP_ERR_OUT_OF_MEMORY", -3: "PSIMP_ERR_TOO_LARGE",
    -4: "PSIMP_ERR_PARSE", -5: "PSIMP_ERR_IO", -6: "PSIMP_ERR_DEGENERATE", -7: "PSIMP_ERR_CANCELLED",
    -8: "PSIMP_ERR_UNSUPPORTED", -9: "PSIMP_ERR_NONFINITE", -10: "PSIMP_ERR_NOT_FOUND", -11: "PSIMP_ERR_INTERNAL",
    -12: "PSIMP_ERR_LIMIT",
}


class Error(Exception):
    """A polysimp call failed. code: the psimp_result (negative); name: e.g. "PSIMP_ERR_PARSE";
    result: psimp_result_string(code); message: the psimp_diag message ("" when the call gave
    none); where: the function, file or pipeline stage; diag: line, byte_offset, skipped."""

    def __init__(self, code, where, diag=None, message=None):
        self.code = int(code)
        self.name = RESULT_NAMES.get(self.code, "PSIMP_RESULT_%d" % self.code)
        self.result = _lib.psimp_result_string(self.code).decode()
        self.where = where
        self.diag = {"line": 0, "byte_offset": 0, "skipped": 0}
        self.message = message or ""
        if diag is not None:
            self.diag = {"line": diag.line, "byte_offset": diag.byte_offset, "skipped": diag.skipped}
            if not self.message:
                self.message = diag.message.decode("utf-8", "replace")
        text = "%s: %s (%s)" % (where, self.result, self.name)
        if self.message:
            text += ": " + self.message
        Exception.__init__(self, text)


def _check(r, where, diag=None, message=None):
    if r != 0:
        raise Error(r, where, diag, message)


# ---------------------------------------------------------------------------------------------
# Options: the C defaults, then the keyword arguments
# ---------------------------------------------------------------------------------------------
# Fields no keyword may set: pointers the binding fills itself (or never), callbacks.
_PRIVATE = {"alloc_ctx", "progress", "progress_user", "callback", "callback_user", "speeds", "footprints",
            "footprint_count", "label_property", "building_info_count", "building_names", "building_attributes",
            "reference_system", "id_prefix"}

_OPTION_KINDS = {
    "read": (ReadOptions, "psimp_read_options_default"),
    "planes": (PlaneOptions, "psimp_plane_options_default"),
    "ground": (GroundOptions, "psimp_ground_options_default"),
    "classes": (ClassOptions, "psimp_class_options_default"),
    "segments": (SegmentOptions, "psimp_segment_options_default"),
    "kinetic": (KineticOptions, "psimp_kinetic_options_default"),
    "simplify": (SimplifyOptions, "psimp_simplify_options_default"),
    "lift": (LiftOptions, "psimp_lift_options_default"),
    "mesh_check": (MeshCheckOptions, "psimp_mesh_check_options_default"),
    "cityjson": (CityjsonOptions, "psimp_cityjson_options_default"),
    "reject": (PlaneRejectOptions, None),
    "reconstruct": (ReconstructOptions, "psimp_reconstruct_options_default"),
    "tile": (TileOptions, "psimp_tile_options_default"),
}


def _default(kind):
    st, fn = _OPTION_KINDS[kind]
    return getattr(_lib, fn)() if fn else st()


def _class_list(arr):
    return [c for c in range(256) if arr[c >> 5] >> (c & 31) & 1]


def _set_classes(arr, value, where):
    if isinstance(value, str):
        if value != "none":
            raise ValueError("%s: a class set is a list of class numbers 0..255 or 'none', not %r" % (where, value))
        value = []
    words = [0] * 8
    for c in value:
        c = _int_value(c, where)
        if not 0 <= c <= 255:
            raise ValueError("%s: class %d is outside 0..255" % (where, c))
        words[c >> 5] |= 1 << (c & 31)
    for k in range(8):
        arr[k] = words[k]


def _int_value(v, where):
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    raise TypeError("%s must be an integer, not %s" % (where, type(v).__name__))


def _apply(o, kwargs, where):
    """Sets the fields of ctypes struct `o` named by kwargs; nested structs take dicts."""
    types = dict(o._fields_)
    for key, v in kwargs.items():
        t = types.get(key)
        name = "%s.%s" % (where, key)
        if t is None or key in _PRIVATE:
            raise TypeError("%s() got an unexpected keyword argument '%s'" % (where, key))
        if isinstance(t, type) and issubclass(t, C.Structure):
            if not isinstance(v, dict):
                raise TypeError("%s takes a dict of its options, not %s" % (name, type(v).__name__))
            _apply(getattr(o, key), v, name)
        elif t is _CLASS_SET:
            _set_classes(getattr(o, key), v, name)
        elif isinstance(t, type) and issubclass(t, C.Array) and t._type_ is _d:
            vals = [float(x) for x in v]
            if len(vals) != t._length_:
                raise ValueError("%s takes %d numbers, not %d" % (name, t._length_, len(vals)))
            arr = getattr(o, key)
            for k, x in enumerate(vals):
                arr[k] = x
        elif t is _d:
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise TypeError("%s must be a number, not %s" % (name, type(v).__name__))
            setattr(o, key, float(v))
        elif t is _sz:
            v = _int_value(v, name)
            if v < 0:
                raise ValueError("%s must be >= 0, not %d" % (name, v))
            setattr(o, key, v)
        elif t is _i:
            v = _int_value(v, name)
            if not -2 ** 31 <= v < 2 ** 31:
                raise ValueError("%s is out of the range of a C int: %d" % (name, v))
            setattr(o, key, v)
        else:
            raise TypeError("%s() got an unexpected keyword argument '%s'" % (where, key))


def _options(kind, kwargs, where):
    o = _default(kind)
    _apply(o, kwargs, where)
    return o


def _to_dict(o):
    out = {}
    for key, t in o._fields_:
        if key in _PRIVATE or key in ("problems",):
            continue
        v = getattr(o, key)
        if isinstance(t, type) and issubclass(t, C.Structure):
            out[key] = _to_dict(v)
        elif t is _CLASS_SET:
            out[key] = _class_list(v)
        elif isinstance(t, type) and issubclass(t, C.Array) and t._type_ is C.c_char:
            out[key] = v.decode("utf-8", "replace")
        elif isinstance(t, type) and issubclass(t, C.Array):
            out[key] = list(v)
        elif t is C.c_char_p:
            out[key] = v.decode() if v is not None else None
        elif t in (_d, _sz, _i, _u32, _i32, _u8):
            out[key] = v
    return out


def defaults(kind):
    """The header's defaults of one options struct as a dict (nested structs as dicts, class sets
    as lists). kind: read, planes, ground, classes, segments, kinetic, simplify, lift, mesh_check,
    cityjson, reject, reconstruct."""
    if kind not in _OPTION_KINDS:
        raise ValueError("defaults(): unknown kind %r (one of %s)" % (kind, ", ".join(sorted(_OPTION_KINDS))))
    return _to_dict(_default(kind))


class _Progress:
    """A Python callable(stage, fraction) -> truthy to cancel, as a C progress callback; an
    exception in it cancels the run and is raised again after the call."""

    def __init__(self, fn):
        self.fn, self.error = fn, None

        def call(user, stage, fraction):
            try:
                return 1 if fn(stage.decode() if stage else "", fraction) else 0
            except BaseException as e:  # noqa: B902 - re-raised after the C call returns
                self.error = e
                return 1

        self.c = PROGRESS_FN(call)

    def reraise(self):
        if self.error is not None:
            raise self.error


# ---------------------------------------------------------------------------------------------
# Arrays between C and NumPy
# ---------------------------------------------------------------------------------------------


def _copy(ptr, dtype, count, shape=None):
    """A NumPy copy of `count` elements of `dtype` at C pointer `ptr` (a ctypes pointer)."""
    dtype = np.dtype(dtype)
    shape = (count,) if shape is None else shape
    if count == 0 or not ptr:
        return np.zeros(shape, dtype)
    addr = C.cast(ptr, C.c_void_p).value
    buf = (C.c_uint8 * (count * dtype.itemsize)).from_address(addr)
    return np.frombuffer(buf, dtype=dtype, count=count).reshape(shape).copy()


def _ptr(arr, ctype):
    return arr.ctypes.data_as(_P(ctype)) if arr is not None and arr.size else None


def _array(x, dtype, shape_tail, name, count=None):
    """x as a C-contiguous array of dtype with shape (n,) + shape_tail (n = count when given)."""
    a = np.ascontiguousarray(x, dtype=dtype)
    want_ndim = 1 + len(shape_tail)
    if a.ndim != want_ndim or tuple(a.shape[1:]) != tuple(shape_tail) or (count is not None and a.shape[0] != count):
        want = ("%s" % count if count is not None else "N",) + tuple(str(s) for s in shape_tail)
        raise ValueError("%s must have shape (%s), not %s" % (name, " x ".join(want), a.shape))
    return a


# ---------------------------------------------------------------------------------------------
# Point clouds
# ---------------------------------------------------------------------------------------------


class PointCloud:
    """Points: xyz (N x 3 float64) and optional per-point normals (N x 3 float64), labels
    (N int32), classification (N uint8, LAS classes) and returns (N uint8: return number in the
    low 4 bits, number of returns in the high 4). skipped: points the reader left out (NaN).
    unit_metres, z_unit_metres: metres per unit of x y and of z as the file declared them (LAS
    coordinate systems; 0 = not declared, metres); reconstruct runs in metres and answers in them."""

    def __init__(self, xyz, normals=None, classification=None, returns=None, labels=None, unit_metres=0.0,
                 z_unit_metres=0.0):
        self.xyz = _array(xyz, np.float64, (3,), "xyz")
        n = len(self.xyz)
        self.normals = None if normals is None else _array(normals, np.float64, (3,), "normals", n)
        self.classification = None if classification is None else _array(classification, np.uint8, (), "classification", n)
        self.returns = None if returns is None else _array(returns, np.uint8, (), "returns", n)
        self.labels = None if labels is None else _array(labels, np.int32, (), "labels", n)
        self.unit_metres = float(unit_metres)
        self.z_unit_metres = float(z_unit_metres)
        self.skipped = 0

    def __len__(self):
        return len(self.xyz)

    def __repr__(self):
        extra = [k for k in ("normals", "classification", "returns", "labels") if getattr(self, k) is not None]
        return "PointCloud(%d points%s)" % (len(self), ", " + ", ".join(extra) if extra else "")

    def _c(self):
        c = CPointCloud()
        c.count = len(self.xyz)
        c.xyz = _ptr(self.xyz, _d)
        c.normals = _ptr(self.normals, _d)
        c.labels = _ptr(self.labels, _i32)
        c.classification = _ptr(self.classification, _u8)
        c.returns = _ptr(self.returns, _u8)
        c.unit_metres = self.unit_metres
        c.z_unit_metres = self.z_unit_metres
        return c

    @staticmethod
    def _from_c(c, diag=None):
        n = c.count
        pc = PointCloud(_copy(c.xyz, np.float64, 3 * n, (n, 3)),
                        normals=_copy(c.normals, np.float64, 3 * n, (n, 3)) if c.normals else None,
                        classification=_copy(c.classification, np.uint8, n) if c.classification else None,
                        returns=_copy(c.returns, np.uint8, n) if c.returns else None,
                        labels=_copy(c.labels, np.int32, n) if c.labels else None,
                        unit_metres=c.unit_metres, z_unit_metres=c.z_unit_metres)
        if diag is not None:
            pc.skipped = diag.skipped
        return pc


def _cloud(points, **extra):
    """A PointCloud from a PointCloud or an N x 3 array (extra: normals, classification, ...)."""
    if isinstance(points, PointCloud):
        if any(v is not None for v in extra.values()):
            raise TypeError("give classification / returns / normals in the PointCloud, not beside it")
        return points
    return PointCloud(points, **extra)


_FORMATS = {"auto": 0, "ply": 1, "obj": 2, "xyz": 3, "las": 4, "laz": 4}


def _read_options(label_property, drop_classes):
    ro = _lib.psimp_read_options_default()
    keep = None
    if label_property is not None:
        keep = label_property.encode()
        ro.label_property = keep
    if drop_classes is not None:
        _set_classes(ro.las_drop_classes, drop_classes, "read_points.drop_classes")
    return ro, keep


def read_points(path, label_property=None, drop_classes=None):
    """Reads a point cloud file by extension (.ply .obj .xyz .txt .las .laz; others sniff).
    label_property: an integer PLY vertex property read into .labels; drop_classes: LAS classes
    left out. Returns a PointCloud (its .skipped: non-finite points left out)."""
    ro, keep = _read_options(label_property, drop_classes)
    c, diag = CPointCloud(), Diag()
    r = _lib.psimp_pointcloud_load(os.fsencode(path), C.byref(ro), C.byref(c), C.byref(diag))
    del keep
    try:
        _check(r, str(path), diag)
        return PointCloud._from_c(c, diag)
    finally:
        _lib.psimp_pointcloud_free(C.byref(c))


def read_points_memory(data, format="auto", label_property=None, drop_classes=None):
    """Reads a point cloud from bytes. format: auto, ply, obj, xyz, las, laz."""
    if format not in _FORMATS:
        raise ValueError("read_points_memory(): unknown format %r (one of %s)" % (format, ", ".join(_FORMATS)))
    data = bytes(data)
    ro, keep = _read_options(label_property, drop_classes)
    c, diag = CPointCloud(), Diag()
    r = _lib.psimp_pointcloud_read_memory(data, len(data), _FORMATS[format], C.byref(ro), C.byref(c), C.byref(diag))
    del keep
    try:
        _check(r, "read_points_memory", diag)
        return PointCloud._from_c(c, diag)
    finally:
        _lib.psimp_pointcloud_free(C.byref(c))


def write_points(path, points, ascii=False, rgb=None):
    """Writes points as PLY (binary, or ASCII with %.17g): xyz, normals, rgb (N x 3 uint8),
    labels and classification when present."""
    cloud = _cloud(points)
    rgb = None if rgb is None else _array(rgb, np.uint8, (3,), "rgb", len(cloud))
    c, diag = cloud._c(), Diag()
    _check(_lib.psimp_pointcloud_save_ply(os.fsencode(path), C.byref(c), _ptr(rgb, _u8), int(bool(ascii)),
                                          C.byref(diag)), str(path), diag)


def estimate_normals(points, k=0, orientation="up"):
    """PCA normals over each point and its k nearest neighbours (k 0: 10), and the planarity
    score lambda0 / (lambda0 + lambda1 + lambda2). orientation: "up" (nz >= 0) or "none".
    Returns (normals N x 3, planarity N)."""
    if orientation not in ("up", "none"):
        raise ValueError("estimate_normals(): orientation is 'up' or 'none', not %r" % (orientation,))
    cloud = _cloud(points)
    n = len(cloud)
    normals, planarity = np.zeros((n, 3)), np.zeros(n)
    c = cloud._c()
    _check(_lib.psimp_pointcloud_estimate_normals(C.byref(c), _int_value(k, "k"), 0 if orientation == "up" else 1,
                                                  None, _ptr(normals, _d), _ptr(planarity, _d)), "estimate_normals")
    return normals, planarity


# ---------------------------------------------------------------------------------------------
# Meshes
# ---------------------------------------------------------------------------------------------
SURFACE_KINDS = {0: "none", 1: "roof", 2: "wall", 3: "ground"}


class Mesh:
    """A polygon mesh: vertices (N x 3 float64); face f has the vertex ids
    face_indices[face_offsets[f]:face_offsets[f + 1]] (uint32), counter-clockwise from outside;
    face_group (F uint32) or None, naming one of the groups (group_names, group_kinds:
    0 none, 1 roof, 2 wall, 3 ground; group_buildings: building id or NONE)."""

    def __init__(self, vertices, face_offsets, face_indices, face_group=None, group_names=(), group_kinds=(),
                 group_buildings=()):
        self.vertices = _array(vertices, np.float64, (3,), "vertices")
        self.face_offsets = _array(face_offsets, np.uint32, (), "face_offsets")
        self.face_indices = _array(face_indices, np.uint32, (), "face_indices")
        if len(self.face_offsets) == 0:
            self.face_offsets = np.zeros(1, np.uint32)
        self.group_names = list(group_names)
        self.group_kinds = _array(np.asarray(group_kinds, dtype=np.int32).reshape(-1), np.int32, (), "group_kinds",
                                  len(self.group_names))
        self.group_buildings = _array(np.asarray(group_buildings, dtype=np.uint32).reshape(-1), np.uint32, (),
                                      "group_buildings", len(self.group_names))
        self.face_group = None if face_group is None else _array(face_group, np.uint32, (), "face_group",
                                                                 self.face_count)
        # per building id: CityJSON ids and attribute objects (set by reconstruct with footprints)
        self.building_names = None
        self.building_attributes = None

    @staticmethod
    def from_faces(vertices, faces, **groups):
        """A mesh from a list of vertex-id sequences, one per face."""
        faces = [np.asarray(f, dtype=np.uint32).reshape(-1) for f in faces]
        offsets = np.zeros(len(faces) + 1, np.uint32)
        offsets[1:] = np.cumsum([len(f) for f in faces]) if faces else []
        idx = np.concatenate(faces) if faces else np.zeros(0, np.uint32)
        return Mesh(vertices, offsets, idx, **groups)

    @property
    def face_count(self):
        return len(self.face_offsets) - 1

    @property
    def faces(self):
        """The faces as a list of uint32 arrays of vertex ids."""
        o = self.face_offsets
        return [self.face_indices[o[f]:o[f + 1]] for f in range(self.face_count)]

    @property
    def face_kind(self):
        """Per face: 0 none, 1 roof, 2 wall, 3 ground (from its group)."""
        if self.face_group is None or not len(self.group_names):
            return np.zeros(self.face_count, np.int32)
        return self.group_kinds[self.face_group]

    @property
    def face_building(self):
        """Per face: its building id, or NONE."""
        if self.face_group is None or not len(self.group_names):
            return np.full(self.face_count, NONE, np.uint32)
        return self.group_buildings[self.face_group]

    def __repr__(self):
        return "Mesh(%d vertices, %d faces, %d groups)" % (len(self.vertices), self.face_count, len(self.group_names))

    def _c(self):
        m = CMesh()
        m.vertex_count = len(self.vertices)
        m.positions = _ptr(self.vertices, _d)
        m.face_count = self.face_count
        m.face_offsets = _ptr(self.face_offsets, _u32)
        m.face_indices = _ptr(self.face_indices, _u32)
        m.face_group = _ptr(self.face_group, _u32)
        n = len(self.group_names)
        m.group_count = n
        if n:
            groups = (MeshGroup * n)()
            for k in range(n):
                name = self.group_names[k].encode()
                if len(name) > 63:
                    raise ValueError("mesh group name %r is longer than 63 bytes" % self.group_names[k])
                groups[k].name = name
                groups[k].kind = int(self.group_kinds[k])
                groups[k].building = int(self.group_buildings[k])
            m.groups = C.cast(groups, _P(MeshGroup))
            m._keep = groups
        return m

    @staticmethod
    def _from_c(c):
        nv, nf, ng = c.vertex_count, c.face_count, c.group_count
        offsets = _copy(c.face_offsets, np.uint32, nf + 1) if nf else np.zeros(1, np.uint32)
        groups = [c.groups[k] for k in range(ng)]
        return Mesh(_copy(c.positions, np.float64, 3 * nv, (nv, 3)), offsets,
                    _copy(c.face_indices, np.uint32, int(offsets[-1])),
                    face_group=_copy(c.face_group, np.uint32, nf) if c.face_group else None,
                    group_names=[g.name.decode("utf-8", "replace") for g in groups],
                    group_kinds=[g.kind for g in groups], group_buildings=[g.building for g in groups])

    def check(self, **options):
        """psimp_mesh_check: planarity, degeneracy, self-intersection per face; orientation,
        closedness, volume per building shell. Options: planarity_tolerance, area_tolerance,
        require_closed, single_shell. Returns the report as a dict ("valid", counts, "problems")."""
        return check_mesh(self, **options)

    def save(self, path, ascii=False):
        """Writes .obj or .ply (binary, ASCII when ascii)."""
        write_mesh(path, self, ascii)

    def save_cityjson(self, path, **options):
        write_cityjson(path, self, **options)

    def cityjson(self, **options):
        return cityjson(self, **options)


def _finish_mesh(cm):
    try:
        return Mesh._from_c(cm)
    finally:
        _lib.psimp_mesh_free(C.byref(cm))


def read_mesh(path):
    """Reads a PLY or OBJ mesh (OBJ `g` groups become the mesh's groups)."""
    cm, diag = CMesh(), Diag()
    r = _lib.psimp_mesh_load(os.fsencode(path), None, C.byref(cm), C.byref(diag))
    try:
        _check(r, str(path), diag)
        return Mesh._from_c(cm)
    finally:
        _lib.psimp_mesh_free(C.byref(cm))


def write_mesh(path, mesh, ascii=False):
    """Writes a mesh by extension: .obj (a `g` line per group change) or .ply."""
    cm, diag = mesh._c(), Diag()
    _check(_lib.psimp_mesh_save(os.fsencode(path), C.byref(cm), int(bool(ascii)), C.byref(diag)), str(path), diag)


def check_mesh(mesh, **options):
    """See Mesh.check."""
    o = _options("mesh_check", options, "check_mesh")
    cm, rep = mesh._c(), MeshCheckReport()
    _check(_lib.psimp_mesh_check(C.byref(cm), C.byref(o), C.byref(rep)), "check_mesh")
    d = _to_dict(rep)
    d["valid"] = bool(rep.valid)
    d["problems"] = [_to_dict(rep.problems[k]) for k in range(min(rep.problem_count, 8))]
    return d


def _cityjson_options(mesh, options, where):
    names = options.pop("building_names", mesh.building_names)
    attrs = options.pop("building_attributes", mesh.building_attributes)
    crs = options.pop("reference_system", None)
    prefix = options.pop("id_prefix", None)
    o = _options("cityjson", options, where)
    keep = []

    def strings(values, what):
        arr = (C.c_char_p * len(values))()
        for k, v in enumerate(values):
            if v is not None:
                b = v.encode() if isinstance(v, str) else bytes(v)
                keep.append(b)
                arr[k] = b
        keep.append(arr)
        return arr

    if crs is not None:
        keep.append(crs.encode())
        o.reference_system = keep[-1]
    if prefix is not None:
        keep.append(prefix.encode())
        o.id_prefix = keep[-1]
    n = max(len(names or ()), len(attrs or ()))
    if n:
        o.building_info_count = n
        if names:
            o.building_names = C.cast(strings(list(names) + [None] * (n - len(names)), "names"), _P(C.c_char_p))
        if attrs:
            o.building_attributes = C.cast(strings(list(attrs) + [None] * (n - len(attrs)), "attrs"), _P(C.c_char_p))
    return o, keep


def cityjson(mesh, **options):
    """The mesh as CityJSON 2.0 (bytes). Options: decimals (0: 3, millimetres),
    reference_system (e.g. "https://www.opengis.net/def/crs/EPSG/0/32631"), id_prefix,
    building_names and building_attributes (lists per building id: CityObject ids and JSON
    attribute objects, None for the default)."""
    o, keep = _cityjson_options(mesh, dict(options), "cityjson")
    chunks = []

    def write(user, data, size):
        chunks.append(C.string_at(data, size))
        return 0

    fn = _WRITE_FN(write)
    cm = mesh._c()
    _check(_lib.psimp_cityjson_write(C.byref(cm), C.byref(o), fn, None), "cityjson")
    del keep
    return b"".join(chunks)


def write_cityjson(path, mesh, **options):
    """Writes the mesh as a CityJSON 2.0 file (see cityjson for the options)."""
    o, keep = _cityjson_options(mesh, dict(options), "write_cityjson")
    cm = mesh._c()
    _check(_lib.psimp_cityjson_save(os.fsencode(path), C.byref(cm), C.byref(o)), str(path))
    del keep


# ---------------------------------------------------------------------------------------------
# Planes, ground, roles
# ---------------------------------------------------------------------------------------------
_DETECTED_PLANE = np.dtype(DetectedPlane)


class Planes:
    """Detected planes: planes (P x 4: nx, ny, nz, d of n.p + d = 0, world), inlier_count, rms,
    kind (0 horizontal, 1 sloped, 2 vertical), centroid (P x 3); labels (N int32: the plane of
    each point, -1 for none); adjacency (A x 2 plane pairs); the scales used: spacing, noise,
    distance_threshold, facade_noise, facade_distance_threshold."""

    def __init__(self, raw, labels, adjacency, scales):
        self._raw = raw
        self.labels = labels
        self.adjacency = adjacency
        for k, v in scales.items():
            setattr(self, k, v)

    _SCALES = ("spacing", "noise", "distance_threshold", "facade_noise", "facade_distance_threshold")

    @property
    def planes(self):
        p = self._raw["plane"]
        return np.stack([p["nx"], p["ny"], p["nz"], p["d"]], axis=1)

    inlier_count = property(lambda self: self._raw["inlier_count"].copy())
    rms = property(lambda self: self._raw["rms"].copy())
    kind = property(lambda self: self._raw["kind"].copy())
    centroid = property(lambda self: self._raw["centroid"].copy())

    def __len__(self):
        return len(self._raw)

    def __repr__(self):
        return "Planes(%d planes over %d points, spacing %.3g m)" % (len(self), len(self.labels), self.spacing)

    def _c(self):
        c = CPlanes()
        c.plane_count = len(self._raw)
        c.planes = _ptr(self._raw, DetectedPlane)
        c.point_count = len(self.labels)
        c.labels = _ptr(self.labels, _i32)
        c.adjacency_count = len(self.adjacency)
        c.adjacency = _ptr(self.adjacency, _u32)
        for k in self._SCALES:
            setattr(c, k, getattr(self, k))
        return c

    @staticmethod
    def _from_c(c):
        return Planes(_copy(c.planes, _DETECTED_PLANE, c.plane_count), _copy(c.labels, np.int32, c.point_count),
                      _copy(c.adjacency, np.uint32, 2 * c.adjacency_count, (c.adjacency_count, 2)),
                      {k: getattr(c, k) for k in Planes._SCALES})


def detect_planes(points, **options):
    """Plane detection by region growing (paper section 4). Options: the fields of
    psimp_plane_options (distance_threshold, normal_threshold, min_region_size, k, spacing,
    noise, normals, orientation, horizontal_angle, vertical_angle, min_adjacency, merge_angle,
    no_merge). Returns Planes (labels: point -> plane)."""
    progress = options.pop("progress", None)
    o = _options("planes", options, "detect_planes")
    prog = _Progress(progress) if progress else None
    if prog:
        o.progress = prog.c
    cloud = _cloud(points)
    cp, out = cloud._c(), CPlanes()
    r = _lib.psimp_planes_detect(C.byref(cp), C.byref(o), C.byref(out))
    try:
        if prog:
            prog.reraise()
        _check(r, "detect_planes")
        return Planes._from_c(out)
    finally:
        _lib.psimp_planes_free(C.byref(out))


def ground_filter(points, **options):
    """The SMRF ground filter: per point 2 = ground, 1 = not ground (uint8). Options: cell,
    max_window, slope, elevation_threshold, elevation_scale."""
    o = _options("ground", options, "ground_filter")
    cloud = _cloud(points)
    out = np.zeros(len(cloud), np.uint8)
    cp = cloud._c()
    _check(_lib.psimp_ground_filter(C.byref(cp), C.byref(o), _ptr(out, _u8) if len(out) else None), "ground_filter")
    return out


ROLE_NAMES = {0: "ignored", 1: "ground", 2: "building", 3: "other"}


def point_roles(points, **options):
    """Point roles (0 ignored, 1 ground, 2 building, 3 other) and the terrain model. Options: the
    fields of psimp_class_options (no_classes, ground_classes, building_classes, ignore_classes
    as class lists, min_height, vegetation_returns, vegetation_planarity, vegetation_coherence, k,
    terrain_cell, ground={...}). Returns a dict: role (N uint8), the counts, ground_source, building_source,
    classes_present and terrain (x0, y0, cell, z (ny x nx), support, covered, rms)."""
    o = _options("classes", options, "point_roles")
    cloud = _cloud(points)
    cp, out = cloud._c(), CPointRoles()
    r = _lib.psimp_point_roles_compute(C.byref(cp), C.byref(o), C.byref(out))
    try:
        _check(r, "point_roles")
        d = _to_dict(out)
        t = out.terrain
        nn = t.nx * t.ny
        d["role"] = _copy(out.role, np.uint8, out.count)
        d["terrain"] = {"x0": t.x0, "y0": t.y0, "cell": t.cell, "rms": t.rms,
                        "z": _copy(t.z, np.float64, nn, (t.ny, t.nx)),
                        "support": _copy(t.support, np.uint8, nn, (t.ny, t.nx)),
                        "covered": _copy(t.covered, np.uint8, nn, (t.ny, t.nx))}
        return d
    finally:
        _lib.psimp_point_roles_free(C.byref(out))


# ---------------------------------------------------------------------------------------------
# Segments, kinetic partition, simplification
# ---------------------------------------------------------------------------------------------
SEGMENT_PROVENANCE = {0: "intersection", 1: "facade", 2: "boundary", 3: "footprint", 4: "extent"}


class SegmentSet:
    """2D segments (S x 4: x0 y0 x1 y1, world metres), provenance (0 intersection, 1 facade,
    2 boundary, 3 footprint, 4 extent), facade_likelihood (S, in [0, 1]) and planes (S x 2:
    the planes each came from, or NONE)."""

    def __init__(self, segments, provenance=None, facade_likelihood=None, planes=None):
        self.segments = _array(segments, np.float64, (4,), "segments")
        n = len(self.segments)
        self.provenance = (np.zeros(n, np.int32) if provenance is None
                           else _array(provenance, np.int32, (), "provenance", n))
        self.facade_likelihood = (np.full(n, 0.5) if facade_likelihood is None
                                  else _array(facade_likelihood, np.float64, (), "facade_likelihood", n))
        self.planes = (np.full((n, 2), NONE, np.uint32) if planes is None
                       else _array(planes, np.uint32, (2,), "planes", n))

    def __len__(self):
        return len(self.segments)

    def __repr__(self):
        return "SegmentSet(%d segments)" % len(self)

    def _c(self):
        c = CSegmentSet()
        c.count = len(self.segments)
        c.segments = _ptr(self.segments, Segment2)
        c.provenance = _ptr(self.provenance, _i)
        c.facade_likelihood = _ptr(self.facade_likelihood, _d)
        c.planes = _ptr(self.planes, _u32)
        return c


def extract_segments(points, planes, **options):
    """2D segments from the cloud and its planes (paper section 4): intersections, facades,
    outlines. Options: the fields of psimp_segment_options (support_distance, gap, min_length,
    parallel_angle, boundary_cell, boundary_tolerance, step_height, spacing, no_boundaries,
    data_edges, no_regularize, snap_angle, buildings_known, min_outline_points) and footprints (S x 4 array
    of segments appended as FOOTPRINT). Returns a SegmentSet."""
    footprints = options.pop("footprints", None)
    o = _options("segments", options, "extract_segments")
    fp = None
    if footprints is not None:
        fp = _array(footprints, np.float64, (4,), "footprints")
        o.footprints = _ptr(fp, Segment2)
        o.footprint_count = len(fp)
    cloud = _cloud(points)
    cp, cpl, out = cloud._c(), planes._c(), CSegmentSet()
    r = _lib.psimp_segments_extract(C.byref(cp), C.byref(cpl), C.byref(o), C.byref(out))
    try:
        _check(r, "extract_segments")
        n = out.count
        return SegmentSet(_copy(out.segments, np.float64, 4 * n, (n, 4)), _copy(out.provenance, np.int32, n),
                          _copy(out.facade_likelihood, np.float64, n), _copy(out.planes, np.uint32, 2 * n, (n, 2)))
    finally:
        _lib.psimp_segment_set_free(C.byref(out))


_PLINE, _PVERT, _PHALF, _PFACE = (np.dtype(t) for t in (PartitionLine, PartitionVertex, PartitionHalfedge, PartitionFace))


class Partition:
    """A convex polygonal partition (paper 6.1), as NumPy arrays.
    vertices (V x 2, world), edges (E x 2 vertex ids, twins once), polygons: polygon_offsets and
    polygon_indices (vertex ids of face f, counter-clockwise: polygon_indices[o[f]:o[f + 1]]);
    lines (L x 3: a, b, c in the normalized frame), line_is_boundary; halfedges (H x 4: origin,
    line, twin, face); faces (F x 2: first half-edge, count); segments (the input segments,
    S x 4 world); frame (cx, cy, scale: world = centre + scale * normalized); box (world xmin,
    ymin, xmax, ymax)."""

    def __init__(self, frame, box, lines, vertices, halfedges, faces, segments, line_segments):
        self.frame = tuple(float(x) for x in frame)
        self.box = np.asarray(box, np.float64)
        self._lines, self._vertices, self._halfedges, self._faces = lines, vertices, halfedges, faces
        self.segments = segments
        self.line_segments = line_segments

    @staticmethod
    def _from_c(c):
        return Partition((c.frame.cx, c.frame.cy, c.frame.scale), list(c.box),
                         _copy(c.lines, _PLINE, c.line_count), _copy(c.vertices, _PVERT, c.vertex_count),
                         _copy(c.halfedges, _PHALF, c.halfedge_count), _copy(c.faces, _PFACE, c.face_count),
                         _copy(c.segments, np.float64, 4 * c.segment_count, (c.segment_count, 4)),
                         _copy(c.line_segments, np.uint32, c.line_segment_count))

    def _c(self):
        c = CPartition()
        c.frame.cx, c.frame.cy, c.frame.scale = self.frame
        for k in range(4):
            c.box[k] = self.box[k]
        c.line_count, c.vertex_count = len(self._lines), len(self._vertices)
        c.halfedge_count, c.face_count = len(self._halfedges), len(self._faces)
        c.lines = _ptr(self._lines, PartitionLine)
        c.vertices = _ptr(self._vertices, PartitionVertex)
        c.halfedges = _ptr(self._halfedges, PartitionHalfedge)
        c.faces = _ptr(self._faces, PartitionFace)
        c.segment_count = len(self.segments)
        c.segments = _ptr(self.segments, Segment2)
        c.line_segment_count = len(self.line_segments)
        c.line_segments = _ptr(self.line_segments, _u32)
        return c

    line_count = property(lambda self: len(self._lines))
    vertex_count = property(lambda self: len(self._vertices))
    face_count = property(lambda self: len(self._faces))

    @property
    def lines(self):
        ln = self._lines["line"]
        return np.stack([ln["a"], ln["b"], ln["c"]], axis=1)

    line_is_boundary = property(lambda self: self._lines["is_boundary"].astype(bool))
    line_segment_first = property(lambda self: self._lines["segment_first"].copy())
    line_segment_count = property(lambda self: self._lines["segment_count"].copy())

    @property
    def vertices_normalized(self):
        return np.stack([self._vertices["x"], self._vertices["y"]], axis=1)

    @property
    def vertices(self):
        cx, cy, s = self.frame
        return np.stack([cx + s * self._vertices["x"], cy + s * self._vertices["y"]], axis=1)

    @property
    def halfedges(self):
        h = self._halfedges
        return np.stack([h["origin"], h["line"], h["twin"], h["face"]], axis=1)

    @property
    def faces(self):
        return np.stack([self._faces["first"], self._faces["count"]], axis=1)

    def _next(self):
        h = np.arange(len(self._halfedges), dtype=np.int64)
        face = self._halfedges["face"].astype(np.int64)
        first = self._faces["first"].astype(np.int64)[face]
        count = self._faces["count"].astype(np.int64)[face]
        return first + (h - first + 1) % count

    @property
    def edges(self):
        """E x 2 vertex ids, one row per edge (twins once), in half-edge order."""
        h = np.arange(len(self._halfedges), dtype=np.int64)
        twin = self._halfedges["twin"].astype(np.int64)
        keep = (twin == NONE) | (twin > h)
        org = self._halfedges["origin"]
        return np.stack([org[keep], org[self._next()[keep]]], axis=1).astype(np.uint32)

    def edge_segments(self):
        """The edges as world segments (E x 4), psimp_partition_edges_world."""
        c, out, n = self._c(), _P(Segment2)(), _sz()
        _check(_lib.psimp_partition_edges_world(C.byref(c), C.byref(out), C.byref(n)), "edge_segments")
        try:
            return _copy(out, np.float64, 4 * n.value, (n.value, 4))
        finally:
            _lib.psimp_partition_free_array(C.byref(c), C.cast(out, C.c_void_p), n.value * C.sizeof(Segment2))

    @property
    def polygon_offsets(self):
        o = np.zeros(len(self._faces) + 1, np.uint32)
        o[1:] = np.cumsum(self._faces["count"])
        return o

    @property
    def polygon_indices(self):
        """Faces are stored face-major (face f owns half-edges first .. first + count), so the
        origins in half-edge order are the polygons one after the other."""
        order = np.concatenate([np.arange(f, f + n) for f, n in zip(self._faces["first"], self._faces["count"])]
                               ) if len(self._faces) else np.zeros(0, np.int64)
        return self._halfedges["origin"][order.astype(np.int64)].astype(np.uint32)

    @property
    def polygons(self):
        """The faces as a list of vertex-id arrays (counter-clockwise)."""
        o, idx = self.polygon_offsets, self.polygon_indices
        return [idx[o[f]:o[f + 1]] for f in range(len(self._faces))]

    def areas(self):
        """Signed area of every face (m^2, positive counter-clockwise)."""
        c = self._c()
        return np.array([_lib.psimp_partition_face_area(C.byref(c), f) for f in range(len(self._faces))])

    def count_orthogonal(self, tol_degrees=1e-4):
        """Pairs of lines meeting at a vertex at 90 degrees within tol_degrees."""
        c = self._c()
        return _lib.psimp_partition_count_orthogonal(C.byref(c), float(tol_degrees))

    def check(self, tolerance=0.0):
        """psimp_partition_check: every invariant; raises Error naming the first violation."""
        c, diag = self._c(), Diag()
        _check(_lib.psimp_partition_check(C.byref(c), float(tolerance), C.byref(diag)), "partition_check", diag)
        return True

    def to_mesh(self, z=0.0):
        """The faces as a flat mesh at height z (world)."""
        c, cm = self._c(), CMesh()
        r = _lib.psimp_partition_to_mesh(C.byref(c), float(z), C.byref(cm))
        try:
            _check(r, "partition_to_mesh")
            return Mesh._from_c(cm)
        finally:
            _lib.psimp_mesh_free(C.byref(cm))

    def __repr__(self):
        return "Partition(%d lines, %d vertices, %d faces)" % (self.line_count, self.vertex_count, self.face_count)


def _segments_array(segments):
    if isinstance(segments, SegmentSet):
        return segments.segments
    return _array(segments, np.float64, (4,), "segments")


def kinetic_partition(segments, **options):
    """The kinetic partition (paper section 5) of the box around the segments (a SegmentSet or
    S x 4 array, world metres). Options: crossings, crossing_time_threshold, box_margin, speeds
    (S positive factors). Returns a Partition."""
    speeds = options.pop("speeds", None)
    progress = options.pop("progress", None)
    o = _options("kinetic", options, "kinetic_partition")
    seg = _segments_array(segments)
    sp = None
    if speeds is not None:
        sp = _array(speeds, np.float64, (), "speeds", len(seg))
        o.speeds = _ptr(sp, _d)
    prog = _Progress(progress) if progress else None
    if prog:
        o.progress = prog.c
    out, diag = CPartition(), Diag()
    r = _lib.psimp_kinetic_partition(_ptr(seg, Segment2), len(seg), C.byref(o), C.byref(out), C.byref(diag))
    try:
        if prog:
            prog.reraise()
        _check(r, "kinetic_partition", diag)
        return Partition._from_c(out)
    finally:
        _lib.psimp_partition_free(C.byref(out))


def simplify(partition, **options):
    """Simplifies a copy of the partition (paper Algorithm 1); the argument is not changed.
    Options: lambda1, lambda2, epsilon, alpha_max, l_min, alpha0, r, alpha_min, d_p, d_l,
    max_rounds (as in psimp_simplify_options: 0 is the default; a negative lambda1 or lambda2
    turns its term off). Returns (Partition, stats dict)."""
    progress = options.pop("progress", None)
    o = _options("simplify", options, "simplify")
    prog = _Progress(progress) if progress else None
    if prog:
        o.progress = prog.c
    src, work, st = partition._c(), CPartition(), SimplifyStats()
    _check(_lib.psimp_partition_copy(C.byref(src), C.byref(work)), "simplify")
    try:
        r = _lib.psimp_simplify(C.byref(work), C.byref(o), C.byref(st))
        if prog:
            prog.reraise()
        _check(r, "simplify")
        return Partition._from_c(work), _to_dict(st)
    finally:
        _lib.psimp_partition_free(C.byref(work))


# ---------------------------------------------------------------------------------------------
# The lift
# ---------------------------------------------------------------------------------------------


class Labelling:
    """The lift's labelling of a partition's cells: face_label (label 0 the ground, k + 1 the
    plane k), face_building (building id or NONE), face_points; per label: label_abc (heights
    z = a (x - origin_x) + b (y - origin_y) + c) and label_usable; building_count,
    building_floor; the graph cut's energy_before / energy_after."""

    def __init__(self, c):
        n, nl = c.face_count, c.label_count
        self.face_label = _copy(c.face_label, np.uint32, n)
        self.face_building = _copy(c.face_building, np.uint32, n)
        self.face_points = _copy(c.face_points, np.uint64, n)
        self.label_abc = _copy(c.label_abc, np.float64, 3 * nl, (nl, 3))
        self.label_usable = _copy(c.label_usable, np.uint8, nl).astype(bool)
        self.building_floor = _copy(c.building_floor, np.float64, c.building_count) if c.building_floor else None
        for k in ("origin_x", "origin_y", "building_count", "assigned_points", "unassigned_points",
                  "candidate_entries", "usable_labels", "energy_before", "energy_after"):
            setattr(self, k, getattr(c, k))

    def __repr__(self):
        return "Labelling(%d cells, %d buildings)" % (len(self.face_label), self.building_count)


def _lift_options(options, where):
    progress = options.pop("progress", None)
    o = _options("lift", options, where)
    prog = _Progress(progress) if progress else None
    if prog:
        o.progress = prog.c
    return o, prog


def lift_label(points, planes, partition, segments=None, **options):
    """Labels every cell of the partition with a plane or the ground (paper 7, eq. 14-15) from
    the points and their planes (as psimp_lift_from_detection: the facade likelihood of each
    partition segment from `segments`, the set the partition was built from). Options: the
    fields of psimp_lift_options. Returns a Labelling."""
    o, prog = _lift_options(dict(options), "lift_label")
    cloud = _cloud(points)
    if len(planes.labels) != len(cloud):
        raise ValueError("lift_label(): the planes label %d points, the cloud has %d" % (len(planes.labels), len(cloud)))
    cpart = partition._c()
    pl = np.ascontiguousarray(planes.planes)
    inp = LiftInput()
    inp.partition = C.pointer(cpart)
    inp.point_count = len(cloud)
    inp.xyz = _ptr(cloud.xyz, _d)
    inp.point_planes = _ptr(planes.labels, _i32)
    inp.plane_count = len(pl)
    inp.planes = _ptr(pl, Plane3)
    if segments is not None and len(segments) == len(partition.segments):
        inp.segment_facade = _ptr(segments.facade_likelihood, _d)
    out = CLiftLabelling()
    r = _lib.psimp_lift_label(C.byref(inp), C.byref(o), C.byref(out))
    try:
        if prog:
            prog.reraise()
        _check(r, "lift_label")
        return Labelling(out)
    finally:
        _lib.psimp_lift_labelling_free(C.byref(out))


def lift(points, planes, partition, segments=None, **options):
    """The lift (paper section 7): the labelling, then the 2.5D mesh (every building a closed
    solid; psimp_lift_from_detection). Options: the fields of psimp_lift_options. Returns
    (Mesh, report dict)."""
    o, prog = _lift_options(dict(options), "lift")
    cloud = _cloud(points)
    cp, cpl, cpart = cloud._c(), planes._c(), partition._c()
    cs = segments._c() if segments is not None else None
    cm, rep = CMesh(), LiftReport()
    r = _lib.psimp_lift_from_detection(C.byref(cp), C.byref(cpl), C.byref(cs) if cs is not None else None,
                                       C.byref(cpart), C.byref(o), C.byref(cm), C.byref(rep))
    try:
        if prog:
            prog.reraise()
        _check(r, "lift")
        return Mesh._from_c(cm), _to_dict(rep)
    finally:
        _lib.psimp_mesh_free(C.byref(cm))


# ---------------------------------------------------------------------------------------------
# The whole pipeline
# ---------------------------------------------------------------------------------------------


class _Footprints:
    """GeoJSON footprints loaded by the C reader, kept for one call."""

    def __init__(self, path):
        self.c, diag = CFootprints(), Diag()
        _check(_lib.psimp_footprints_load(os.fsencode(path), None, C.byref(self.c), C.byref(diag)), str(path), diag)

    def names(self):
        n = self.c.feature_count
        def text(arr, k):
            return arr[k].decode() if arr and arr[k] is not None else None
        return ([text(self.c.ids, k) for k in range(n)], [text(self.c.properties, k) for k in range(n)])

    def free(self):
        _lib.psimp_footprints_free(C.byref(self.c))


def reconstruct(points, footprints=None, progress=None, **options):
    """The whole pipeline (psimp_reconstruct): roles and terrain, planes, segments, kinetic
    partition, simplification, lift. points: a PointCloud or N x 3 array. Options: no_simplify,
    no_roles, and the sub-options as dicts: planes, segments, kinetic, simplify, lift, classes,
    reject (e.g. lift={"mu": 1.0}, classes={"no_classes": 1}). footprints: a GeoJSON path (one
    building per feature). progress: callable(stage, fraction), truthy to cancel.
    Returns (Mesh, report dict). Errors name the failing stage (Error.where)."""
    o = _options("reconstruct", options, "reconstruct")
    prog = _Progress(progress) if progress else None
    if prog:
        o.progress = prog.c
    fp = _Footprints(footprints) if footprints is not None else None
    try:
        if fp:
            o.footprints = C.pointer(fp.c)
        cloud = _cloud(points)
        cp, cm, rep = cloud._c(), CMesh(), ReconstructReport()
        r = _lib.psimp_reconstruct(C.byref(cp), C.byref(o), C.byref(cm), C.byref(rep))
        try:
            if prog:
                prog.reraise()
            if r != 0:
                stage = rep.failed_stage.decode() if rep.failed_stage else "reconstruct"
                raise Error(r, "reconstruct: " + stage, rep.diag)
            mesh = Mesh._from_c(cm)
            report = _to_dict(rep)
            if fp:
                mesh.building_names, mesh.building_attributes = fp.names()
            return mesh, report
        finally:
            _lib.psimp_mesh_free(C.byref(cm))
    finally:
        if fp:
            fp.free()


def reconstruct_epsilon(planes, epsilon=0.0):
    """The simplification's epsilon that reconstruct uses: epsilon when positive, else 0.6 point
    spacings of the detection (psimp_reconstruct_epsilon)."""
    c = planes._c()
    return _lib.psimp_reconstruct_epsilon(C.byref(c), float(epsilon))


def reconstruct_box_margin(points, segments, margin=0.0):
    """The kinetic box margin that reconstruct uses so that the box covers the points' extent
    (psimp_reconstruct_box_margin)."""
    cloud = _cloud(points)
    cp, cs = cloud._c(), segments._c()
    return _lib.psimp_reconstruct_box_margin(C.byref(cp), C.byref(cs), float(margin))


# ---------------------------------------------------------------------------------------------
# Tiles and CityJSONSeq (>>tiles)
# ---------------------------------------------------------------------------------------------


def _tile_options(options, where):
    """psimp_tile_options from keywords: size, overlap, max_building_size, cell, pad, min_points,
    translate (3 numbers), cityjson={decimals}, reconstruct={...}; reference_system and
    id_prefix as strings."""
    crs = options.pop("reference_system", None)
    prefix = options.pop("id_prefix", None)
    o = _options("tile", options, where)
    keep = []
    if crs is not None:
        keep.append(crs.encode())
        o.cityjson.reference_system = keep[-1]
    if prefix is not None:
        keep.append(prefix.encode())
        o.cityjson.id_prefix = keep[-1]
    return o, keep


def _collect():
    chunks = []

    def write(user, data, size):
        chunks.append(C.string_at(data, size))
        return 0
    return chunks, _WRITE_FN(write)


def cityjsonseq_header(**options):
    """The first line of a CityJSONSeq (bytes, newline-terminated) for the job's options
    (translate, cityjson={"decimals": ...}, reference_system)."""
    o, keep = _tile_options(dict(options), "cityjsonseq_header")
    chunks, fn = _collect()
    _check(_lib.psimp_cityjsonseq_header_write(C.byref(o), fn, None), "cityjsonseq_header")
    del keep
    return b"".join(chunks)


def tile_overlap(**options):
    """The overlap (metres) that these tile options use (the default: max_building_size / 2 +
    pad + 2 cell)."""
    o, keep = _tile_options(dict(options), "tile_overlap")
    return _lib.psimp_tile_overlap(C.byref(o))


def tile_reconstruct(points, core, progress=None, footprints=None, **options):
    """Reconstructs the buildings owned by the tile of core (x0, y0, x1, y1), [x0, x1) x [y0, y1),
    from `points` (the core and its margin: a PointCloud, an N x 3 array, or a file path, read
    by the C reader and never copied), as psimp_tile_reconstruct. Options: the fields of
    psimp_tile_options (size, overlap, max_building_size, cell, pad, min_points, translate: the
    job's CityJSON translate, the same for every tile), cityjson={"decimals": ...},
    reconstruct={... as reconstruct()}, reference_system, id_prefix; footprints: a GeoJSON path
    (each feature a building, named by its id).
    Returns (lines, report): the CityJSONFeature lines (bytes, each newline-terminated) in id
    order, and the report as a dict (cut > 0: the overlap was too small for some building)."""
    x0, y0, x1, y1 = (float(v) for v in core)
    o, keep = _tile_options(dict(options), "tile_reconstruct")
    prog = _Progress(progress) if progress else None
    if prog:
        o.progress = prog.c
    chunks, fn = _collect()
    rep = TileReport()
    fp = _Footprints(footprints) if footprints is not None else None
    if fp:
        o.reconstruct.footprints = C.pointer(fp.c)
    try:
        r = _tile_run(points, x0, y0, x1, y1, o, fn, rep)
    finally:
        if fp:
            fp.free()
    del keep
    if prog:
        prog.reraise()
    if r != 0:
        stage = rep.failed_stage.decode() if rep.failed_stage else "tile"
        raise Error(r, "tile_reconstruct: " + stage, rep.diag)
    text = b"".join(chunks)
    lines = [ln + b"\n" for ln in text.split(b"\n")[:-1]] if text else []
    return lines, _to_dict(rep)


def _tile_run(points, x0, y0, x1, y1, o, fn, rep):
    if isinstance(points, (str, bytes, os.PathLike)):
        # a file: read by C and given to C as it is, without a NumPy copy (half the peak memory)
        cp, diag = CPointCloud(), Diag()
        r = _lib.psimp_pointcloud_load(os.fsencode(points), None, C.byref(cp), C.byref(diag))
        try:
            _check(r, os.fsdecode(points), diag)
            r = _lib.psimp_tile_reconstruct(C.byref(cp), x0, y0, x1, y1, C.byref(o), fn, None, C.byref(rep))
        finally:
            _lib.psimp_pointcloud_free(C.byref(cp))
    else:
        cp = _cloud(points)._c()
        r = _lib.psimp_tile_reconstruct(C.byref(cp), x0, y0, x1, y1, C.byref(o), fn, None, C.byref(rep))
    return r


def _doc_defaults():
    """Appends each function's option defaults (read from C) to its docstring."""
    for fn, kind in ((detect_planes, "planes"), (ground_filter, "ground"), (point_roles, "classes"),
                     (extract_segments, "segments"), (kinetic_partition, "kinetic"), (simplify, "simplify"),
                     (lift, "lift"), (lift_label, "lift"), (check_mesh, "mesh_check"), (cityjson, "cityjson"),
                     (reconstruct, "reconstruct"), (tile_reconstruct, "tile")):
        d = defaults(kind)
        flat = ", ".join("%s=%r" % (k, v) for k, v in d.items() if not isinstance(v, dict))
        nested = [k for k, v in d.items() if isinstance(v, dict)]
        fn.__doc__ = (fn.__doc__ or "") + "\n\n    Defaults (from C): " + flat + (
            "; nested: " + ", ".join(nested) + " (see defaults(%r))" % kind if nested else "")


_doc_defaults()
