/* examples/python/libpolysimp.c - the header as a shared library for the Python binding
 * (examples/python/polysimp.py, ctypes). `make python` builds build/libpolysimp.so.
 *
 * Besides the header's own API it exports psimp_py_sizeof_<struct>() for every struct that the
 * binding mirrors: polysimp.py compares them with ctypes.sizeof at import, so a header that grows
 * a field fails there, naming the struct, instead of corrupting memory. */
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"

#define PSIMP_PY_SIZEOF(name) \
    size_t psimp_py_sizeof_##name(void); \
    size_t psimp_py_sizeof_##name(void) { return sizeof(psimp_##name); }

PSIMP_PY_SIZEOF(diag)
PSIMP_PY_SIZEOF(pointcloud)
PSIMP_PY_SIZEOF(mesh_group)
PSIMP_PY_SIZEOF(mesh)
PSIMP_PY_SIZEOF(frame)
PSIMP_PY_SIZEOF(segment2)
PSIMP_PY_SIZEOF(plane3)
PSIMP_PY_SIZEOF(partition_line)
PSIMP_PY_SIZEOF(partition_vertex)
PSIMP_PY_SIZEOF(partition_halfedge)
PSIMP_PY_SIZEOF(partition_face)
PSIMP_PY_SIZEOF(partition)
PSIMP_PY_SIZEOF(kinetic_options)
PSIMP_PY_SIZEOF(simplify_options)
PSIMP_PY_SIZEOF(simplify_stats)
PSIMP_PY_SIZEOF(read_options)
PSIMP_PY_SIZEOF(detected_plane)
PSIMP_PY_SIZEOF(planes)
PSIMP_PY_SIZEOF(plane_options)
PSIMP_PY_SIZEOF(ground_options)
PSIMP_PY_SIZEOF(segment_set)
PSIMP_PY_SIZEOF(segment_options)
PSIMP_PY_SIZEOF(lift_options)
PSIMP_PY_SIZEOF(lift_input)
PSIMP_PY_SIZEOF(lift_labelling)
PSIMP_PY_SIZEOF(lift_report)
PSIMP_PY_SIZEOF(terrain)
PSIMP_PY_SIZEOF(mesh_check_options)
PSIMP_PY_SIZEOF(mesh_problem)
PSIMP_PY_SIZEOF(mesh_check_report)
PSIMP_PY_SIZEOF(cityjson_options)
PSIMP_PY_SIZEOF(class_options)
PSIMP_PY_SIZEOF(point_roles)
PSIMP_PY_SIZEOF(plane_reject_options)
PSIMP_PY_SIZEOF(footprints)
PSIMP_PY_SIZEOF(reconstruct_options)
PSIMP_PY_SIZEOF(reconstruct_report)
PSIMP_PY_SIZEOF(tile_options)
PSIMP_PY_SIZEOF(tile_report)
