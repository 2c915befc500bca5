"""tests/test_python.py - the Python binding (examples/python/polysimp.py) against the C library
and the command-line program: same results, valid meshes, errors as exceptions, C defaults.

usage: POLYSIMP_LIB=build/libpolysimp.so python3 tests/test_python.py BUILD_DIR
(tests/test_python.sh finds a python3 with NumPy and runs this). Prints "pass NAME" / "FAIL NAME"
and "N passed, N failed, N skipped"."""
import ctypes
import gc
import hashlib
import json
import os
import shutil
import subprocess
import sys
import traceback
import unittest

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "examples", "python"))
BUILD = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else "build")
TMP = os.path.join(BUILD, "python_tmp")
import polysimp as ps  # noqa: E402


def run(*args):
    """Runs a program of BUILD; its stdout (stderr shown on failure)."""
    p = subprocess.run([os.path.join(BUILD, args[0])] + [str(a) for a in args[1:]], capture_output=True, text=True)
    if p.returncode != 0:
        raise AssertionError("%s failed (%d): %s" % (" ".join(map(str, args)), p.returncode, p.stderr))
    return p.stdout


def tmp(name):
    return os.path.join(TMP, name)


def read(path):
    with open(path, "rb") as f:
        return f.read()


def mesh_hash(m):
    h = hashlib.sha256()
    for a in (m.vertices, m.face_offsets, m.face_indices):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


class Scenes:
    """Generated inputs, made once: two buildings (PLY, no classes) and a house beside a tree
    (LAS with classes and returns)."""
    done = False

    @classmethod
    def make(cls):
        if not cls.done:
            run("make_scene", tmp("two.ply"), "--seed", 3, "--buildings", 2)
            run("make_scene", tmp("house.las"), "--scene", "house-tree", "--seed", 5)
            cls.done = True


class TestBinding(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        Scenes.make()
        cls.two = ps.read_points(tmp("two.ply"))
        cls.house = ps.read_points(tmp("house.las"))

    # ---- the binding's own checks ----
    def test_struct_sizes_are_checked_at_import(self):
        class Short(ctypes.Structure):
            _fields_ = [("line", ctypes.c_size_t)]
        saved = dict(ps._MIRRORED)
        try:
            ps._MIRRORED.clear()
            ps._MIRRORED[Short] = "diag"
            with self.assertRaises(ImportError) as cm:
                ps._load()
            self.assertIn("psimp_diag", str(cm.exception))
        finally:
            ps._MIRRORED.clear()
            ps._MIRRORED.update(saved)
        ps._load()  # the real mirrors pass

    def test_defaults_are_the_c_defaults(self):
        s = ps.defaults("simplify")
        self.assertEqual((s["lambda1"], s["lambda2"], s["epsilon"], s["alpha_max"], s["l_min"], s["max_rounds"]),
                         (0.6, 20.0, 0.5, 5.0, 1.0, 400))
        r = ps.defaults("reconstruct")
        self.assertEqual(r["simplify"]["epsilon"], 0.0)  # derived from the spacing in the pipeline
        self.assertEqual(r["classes"]["ground_classes"], [2])
        self.assertEqual(r["classes"]["building_classes"], [6])
        self.assertEqual(r["classes"]["ignore_classes"], [3, 4, 5, 7, 9, 18])
        self.assertEqual(r["no_simplify"], 0)
        self.assertTrue(all(v == 0 for v in ps.defaults("lift").values()))
        self.assertEqual(ps.defaults("kinetic"), {"crossings": 0, "crossing_time_threshold": 0.0, "box_margin": 0.0,
                                                  "time_budget": 0.0})
        # every kind: the dict given back as keywords builds the C default, field by field
        for kind in ps._OPTION_KINDS:
            c_default = ps._default(kind)
            rebuilt = ps._options(kind, ps.defaults(kind), kind)
            self.assertEqual(ps._to_dict(rebuilt), ps._to_dict(c_default), kind)
        # a keyword changes its field and nothing else
        o = ps._options("reconstruct", {"lift": {"mu": 1.25}, "no_simplify": 1}, "reconstruct")
        d, want = ps._to_dict(o), ps.defaults("reconstruct")
        want["lift"]["mu"], want["no_simplify"] = 1.25, 1
        self.assertEqual(d, want)

    def test_bad_keywords(self):
        with self.assertRaisesRegex(TypeError, "'frobnicate'"):
            ps.detect_planes(self.two, frobnicate=1)
        with self.assertRaisesRegex(TypeError, "'mu_'"):
            ps.reconstruct(self.two, lift={"mu_": 1.0})
        with self.assertRaisesRegex(TypeError, "'alloc_ctx'"):
            ps.kinetic_partition([[0, 0, 1, 1]], alloc_ctx=None)
        with self.assertRaisesRegex(TypeError, "crossings must be an integer"):
            ps.kinetic_partition([[0, 0, 1, 1]], crossings=1.5)
        with self.assertRaisesRegex(TypeError, "lambda1 must be a number"):
            ps.simplify(ps.kinetic_partition([[0, 0, 1, 1]]), lambda1="big")
        with self.assertRaisesRegex(ValueError, "min_region_size must be >= 0"):
            ps.detect_planes(self.two, min_region_size=-3)
        with self.assertRaisesRegex(ValueError, "outside 0..255"):
            ps.reconstruct(self.house, classes={"ground_classes": [2, 300]})
        with self.assertRaisesRegex(TypeError, "takes a dict"):
            ps.reconstruct(self.two, lift=1.0)

    def test_errors_carry_code_and_diag(self):
        with self.assertRaises(ps.Error) as cm:
            ps.read_points(tmp("does_not_exist.ply"))
        e = cm.exception
        self.assertEqual((e.code, e.name), (-5, "PSIMP_ERR_IO"))
        self.assertEqual(e.result, "input/output error")
        self.assertIn("does_not_exist.ply", e.message)
        with open(tmp("bad.ply"), "w") as f:
            f.write("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                    "property float z\nend_header\n1 2 3\n4 5 banana\n")
        with self.assertRaises(ps.Error) as cm:
            ps.read_points(tmp("bad.ply"))
        e = cm.exception
        self.assertEqual(e.code, -4)
        self.assertEqual(e.diag["line"], 9)
        self.assertIn("banana", e.message)
        self.assertIn("banana", str(e))
        with self.assertRaises(ps.Error) as cm:
            ps.read_points_memory(b"1 2 3\n4 5\n", format="xyz")
        self.assertEqual((cm.exception.code, cm.exception.diag["line"]), (-4, 2))
        with self.assertRaises(ps.Error) as cm:
            ps.tile_reconstruct(tmp("no_tile.las"), (0, 0, 10, 10))
        self.assertEqual(cm.exception.code, -5)
        self.assertIn("no_tile.las", cm.exception.message)
        with self.assertRaises(ps.Error) as cm:
            ps.kinetic_partition([[0, 0, 1, 1], [0, 0, 1, np.nan]])
        self.assertEqual(cm.exception.code, -9)
        self.assertIn("segment 1", cm.exception.message)
        # a value the C side refuses: the code, and the stage that refused it
        with self.assertRaises(ps.Error) as cm:
            ps.kinetic_partition([[0, 0, 1, 1]], crossings=-1)
        self.assertEqual(cm.exception.name, "PSIMP_ERR_INVALID_ARGUMENT")
        with self.assertRaises(ps.Error) as cm:
            ps.reconstruct(self.two, kinetic={"crossings": -1})
        self.assertEqual((cm.exception.code, cm.exception.where), (-1, "reconstruct: kinetic"))
        with self.assertRaises(ps.Error) as cm:
            ps.write_mesh(tmp("x.png"), ps.Mesh.from_faces([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
        self.assertEqual(cm.exception.code, -8)
        # footprints that hold no point: the pipeline's diag names the problem
        far = {"type": "FeatureCollection", "features": [{"type": "Feature", "id": "far", "geometry": {
            "type": "Polygon", "coordinates": [[[1e6, 1e6], [1e6 + 10, 1e6], [1e6 + 10, 1e6 + 10], [1e6, 1e6]]]}}]}
        with open(tmp("far.geojson"), "w") as f:
            json.dump(far, f)
        with self.assertRaises(ps.Error) as cm:
            ps.reconstruct(self.house, footprints=tmp("far.geojson"))
        self.assertEqual(cm.exception.where, "reconstruct: footprints")
        self.assertIn("contains", cm.exception.message)

    # ---- the pipeline equals the command line ----
    def test_reconstruct_equals_cli(self):
        m, rep = ps.reconstruct(self.two)
        m.save(tmp("two_py.obj"))
        run("polysimp", "reconstruct", tmp("two.ply"), "-o", tmp("two_cli.obj"), "--quiet")
        self.assertEqual(read(tmp("two_py.obj")), read(tmp("two_cli.obj")))
        back = ps.read_mesh(tmp("two_cli.obj"))
        self.assertEqual(back.face_count, m.face_count)
        np.testing.assert_array_equal(back.vertices, m.vertices)
        self.assertEqual(rep["faces"], m.face_count)
        self.assertEqual(rep["lift"]["buildings"], 2)
        chk = m.check(require_closed=1)
        self.assertTrue(chk["valid"], chk["problems"])
        self.assertEqual(chk["valid_shells"], 2)
        # with classes and returns, and with options, in CityJSON
        for args, kw in (([], {}), (["--no-classes"], {"classes": {"no_classes": 1}}),
                         (["--mu", "1.0", "--no-simplify"], {"lift": {"mu": 1.0}, "no_simplify": 1})):
            m, rep = ps.reconstruct(self.house, **kw)
            run("polysimp", "reconstruct", tmp("house.las"), "-o", tmp("house_cli.city.json"), "--quiet", *args)
            self.assertEqual(m.cityjson(), read(tmp("house_cli.city.json")), args)
            self.assertGreaterEqual(rep["lift"]["buildings"], 1)
            self.assertTrue(m.check()["valid"], args)

    def test_stages_equal_the_pipeline(self):
        """planes -> segments -> kinetic -> simplify -> lift one by one give psimp_reconstruct's
        mesh bit for bit (no_roles: the paper's setting)."""
        c = self.two
        planes = ps.detect_planes(c)
        segs = ps.extract_segments(c, planes)
        part = ps.kinetic_partition(segs, box_margin=ps.reconstruct_box_margin(c, segs))
        simp, stats = ps.simplify(part, epsilon=ps.reconstruct_epsilon(planes))
        mesh, rep = ps.lift(c, planes, simp, segs)
        whole, wrep = ps.reconstruct(c, no_roles=1)
        self.assertEqual(mesh_hash(mesh), mesh_hash(whole))
        np.testing.assert_array_equal(mesh.face_group, whole.face_group)
        self.assertEqual(mesh.group_names, whole.group_names)
        self.assertEqual((wrep["planes"], wrep["segments"], wrep["kinetic_polygons"], wrep["polygons_out"]),
                         (len(planes), len(segs), part.face_count, simp.face_count))
        self.assertEqual(wrep["simplify"]["iterations"], stats["iterations"])
        self.assertEqual(rep["buildings"], 2)

    # ---- arrays out ----
    def test_planes_and_labels(self):
        c = self.two
        planes = ps.detect_planes(c)
        n, p = len(c), len(planes)
        self.assertEqual(planes.labels.shape, (n,))
        self.assertGreater(p, 4)
        self.assertTrue(((planes.labels >= -1) & (planes.labels < p)).all())
        np.testing.assert_allclose(np.linalg.norm(planes.planes[:, :3], axis=1), 1.0, atol=1e-12)
        self.assertEqual(int(np.bincount(planes.labels[planes.labels >= 0], minlength=p).sum()),
                         int(planes.inlier_count.sum()))
        # inliers lie near their plane
        lab = planes.labels
        mine = lab >= 0
        d = np.abs(np.einsum("ij,ij->i", c.xyz[mine], planes.planes[lab[mine], :3]) + planes.planes[lab[mine], 3])
        self.assertLess(float(np.median(d)), 3 * planes.distance_threshold)
        self.assertTrue((planes.adjacency[:, 0] < planes.adjacency[:, 1]).all())
        segs = ps.extract_segments(c, planes)
        part = ps.kinetic_partition(segs)
        lab = ps.lift_label(c, planes, part, segs)
        self.assertEqual(lab.face_label.shape, (part.face_count,))
        self.assertTrue((lab.face_label <= p).all())
        self.assertEqual(lab.label_abc.shape, (p + 1, 3))
        self.assertTrue((lab.face_building[lab.face_label == 0] == ps.NONE).all())
        self.assertEqual(lab.building_count, 2)
        self.assertEqual(int(lab.face_points.sum()), lab.assigned_points)
        self.assertLessEqual(lab.energy_after, lab.energy_before)

    def test_partition_arrays(self):
        planes = ps.detect_planes(self.two)
        part = ps.kinetic_partition(ps.extract_segments(self.two, planes))
        for p in (part, ps.simplify(part)[0]):
            self.assertTrue(p.check())
            v, e, f = p.vertex_count, len(p.edges), p.face_count
            self.assertEqual(v - e + f, 1)  # Euler, the outer face not counted
            areas = p.areas()
            self.assertTrue((areas > 0).all())
            bx = p.box
            self.assertAlmostEqual(areas.sum() / ((bx[2] - bx[0]) * (bx[3] - bx[1])), 1.0, places=9)
            xy = p.vertices
            segs = p.edge_segments()
            np.testing.assert_array_equal(np.hstack([xy[p.edges[:, 0]], xy[p.edges[:, 1]]]), segs)
            # shoelace over the polygons gives the C areas
            sl = [0.5 * np.sum(xy[q, 0] * np.roll(xy[q, 1], -1) - np.roll(xy[q, 0], -1) * xy[q, 1]) for q in p.polygons]
            np.testing.assert_allclose(sl, areas, rtol=0, atol=1e-12 * areas.sum())
            self.assertEqual(p.to_mesh(3.0).face_count, f)
            self.assertEqual(p.line_is_boundary.sum(), 4)
        # a broken partition is reported, not crashed on
        bad = ps.Partition(part.frame, part.box, part._lines, part._vertices.copy(), part._halfedges.copy(),
                           part._faces, part.segments, part.line_segments)
        bad._halfedges["origin"][0] = 10 ** 6
        with self.assertRaises(ps.Error) as cm:
            bad.check()
        self.assertEqual(cm.exception.name, "PSIMP_ERR_INTERNAL")
        self.assertTrue(cm.exception.message)

    def test_points_from_numpy(self):
        """A flat-roofed box on flat ground, sampled in NumPy from above and from the sides."""
        rng = np.random.default_rng(11)
        g = np.mgrid[-15:15:0.3, -15:15:0.3].reshape(2, -1).T
        inside = (np.abs(g[:, 0]) < 5) & (np.abs(g[:, 1]) < 4)
        z = np.where(inside, 6.0, 0.0)
        pts = [np.column_stack([g, z])]
        t = np.arange(-5, 5, 0.3)
        h = np.arange(0.2, 6, 0.3)
        for x in (-5.0, 5.0):
            yy, zz = np.meshgrid(np.arange(-4, 4, 0.3), h)
            pts.append(np.column_stack([np.full(yy.size, x), yy.ravel(), zz.ravel()]))
        for y in (-4.0, 4.0):
            xx, zz = np.meshgrid(t, h)
            pts.append(np.column_stack([xx.ravel(), np.full(xx.size, y), zz.ravel()]))
        xyz = np.vstack(pts) + rng.normal(0, 0.01, (sum(len(p) for p in pts), 3))
        m, rep = ps.reconstruct(xyz, no_roles=1)
        self.assertEqual(rep["lift"]["buildings"], 1)
        chk = m.check(require_closed=1)
        self.assertTrue(chk["valid"], chk["problems"])
        roof = m.face_kind == 1
        self.assertGreater(roof.sum(), 0)
        roof_z = m.vertices[np.concatenate([f for f, r in zip(m.faces, roof) if r])][:, 2]
        self.assertLess(float(np.abs(roof_z - 6.0).max()), 0.1)
        area = sum(abs(0.5 * np.sum(m.vertices[f, 0] * np.roll(m.vertices[f, 1], -1) -
                                    np.roll(m.vertices[f, 0], -1) * m.vertices[f, 1]))
                   for f, r in zip(m.faces, roof) if r)
        self.assertAlmostEqual(area / 80.0, 1.0, delta=0.05)
        self.assertTrue((m.face_building[m.face_kind != 3] == 0).all())

    def test_normals_ground_roles(self):
        c = self.house
        normals, planarity = ps.estimate_normals(c.xyz[:20000])
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
        self.assertTrue((normals[:, 2] >= 0).all())
        self.assertTrue(((planarity >= 0) & (planarity <= 1.0 / 3.0 + 1e-12)).all())
        g = ps.ground_filter(ps.PointCloud(c.xyz))
        self.assertEqual(set(np.unique(g)), {1, 2})
        truth = c.classification == 2  # the generator's classes: a few per cent wrong on purpose
        self.assertGreater(float(np.mean((g == 2) == truth)), 0.9)
        roles = ps.point_roles(c)
        _, rep = ps.reconstruct(c)
        self.assertEqual(roles["role"].shape, (len(c),))
        self.assertEqual([int((roles["role"] == k).sum()) for k in (1, 2, 3, 0)],
                         [rep["ground_points"], rep["building_points"], rep["other_points"], rep["ignored_points"]])
        self.assertEqual((roles["ground_source"], roles["building_source"]), (1, 1))  # from the classes
        t = roles["terrain"]
        self.assertEqual(t["z"].shape, t["covered"].shape)
        self.assertTrue(np.isfinite(t["z"]).all())

    # ---- files ----
    def test_files_round_trip(self):
        c = ps.PointCloud(self.house.xyz[:5000], classification=self.house.classification[:5000])
        for ascii in (False, True):
            ps.write_points(tmp("pts.ply"), c, ascii=ascii)
            back = ps.read_points(tmp("pts.ply"))
            np.testing.assert_array_equal(back.xyz, c.xyz)
        xyz_text = "".join("%.17g %.17g %.17g\n" % tuple(p) for p in c.xyz[:100])
        np.testing.assert_array_equal(ps.read_points_memory(xyz_text.encode()).xyz, c.xyz[:100])
        self.assertIsNotNone(self.house.classification)
        self.assertIsNotNone(self.house.returns)
        self.assertEqual(ps.read_points(tmp("house.las"), drop_classes=[2]).xyz.shape[0],
                         int((self.house.classification != 2).sum()))
        m, _ = ps.reconstruct(self.two)
        for ext in ("ply", "obj"):
            m.save(tmp("m." + ext))
            back = ps.read_mesh(tmp("m." + ext))
            np.testing.assert_array_equal(back.vertices, m.vertices)
            np.testing.assert_array_equal(back.face_indices, m.face_indices)
        m.save_cityjson(tmp("m.city.json"), reference_system="https://www.opengis.net/def/crs/EPSG/0/32631")
        doc = json.loads(read(tmp("m.city.json")))
        self.assertEqual(doc["type"], "CityJSON")
        self.assertIn("32631", doc["metadata"]["referenceSystem"])
        named = json.loads(m.cityjson(building_names=["a", "b"], building_attributes=['{"h": 1}', None]))
        self.assertEqual(sorted(named["CityObjects"]), ["a", "b"])
        self.assertEqual(named["CityObjects"]["a"]["attributes"], {"h": 1})

    def test_mesh_check_finds_problems(self):
        v = [[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]]
        chk = ps.check_mesh(ps.Mesh.from_faces(v, [[0, 1, 2, 3]]))
        self.assertFalse(chk["valid"])
        self.assertEqual(chk["nonplanar_faces"], 1)
        self.assertEqual(chk["problems"][0]["kind"], 3)
        self.assertTrue(ps.check_mesh(ps.Mesh.from_faces(v[:3], [[0, 1, 2]]))["valid"])

    def test_progress_and_cancel(self):
        seen = set()
        ps.reconstruct(self.two, progress=lambda stage, f: seen.add(stage))
        self.assertTrue({"planes", "kinetic", "lift"} <= seen, seen)
        with self.assertRaises(ps.Error) as cm:
            ps.reconstruct(self.two, progress=lambda stage, f: stage == "kinetic")
        self.assertEqual(cm.exception.name, "PSIMP_ERR_CANCELLED")

        def boom(stage, f):
            raise KeyError("from the callback")
        with self.assertRaisesRegex(KeyError, "from the callback"):
            ps.detect_planes(self.two, progress=boom)

    def test_no_leaks(self):
        """Twenty more runs of every call leave the C heap as it was, up to Python's own caches
        (a few KiB): a leaked mesh, partition or cloud per call would grow it by twenty times
        its size."""
        try:
            libc = ctypes.CDLL(None)
            mallinfo2 = libc.mallinfo2
        except (OSError, AttributeError):
            self.skipTest("no glibc mallinfo2 here")

        class MallInfo2(ctypes.Structure):
            _fields_ = [(n, ctypes.c_size_t) for n in
                        "arena ordblks smblks hblks hblkhd usmblks fsmblks uordblks fordblks keepcost".split()]
        mallinfo2.restype = MallInfo2

        def used():
            gc.collect()
            mi = mallinfo2()
            return mi.uordblks + mi.hblkhd
        c = self.two
        planes = ps.detect_planes(c)
        segs = ps.extract_segments(c, planes)
        part = ps.kinetic_partition(segs)
        calls = {
            "read_points": (lambda: ps.read_points(tmp("two.ply")), 24 * len(c)),
            "reconstruct": (lambda: ps.reconstruct(c), None),
            "planes": (lambda: ps.detect_planes(c), 4 * len(c)),
            "simplify": (lambda: ps.simplify(part), None),
            "lift": (lambda: ps.lift(c, planes, part, segs), None),
            "error": (lambda: self.assertRaises(ps.Error, ps.reconstruct, c, kinetic={"crossings": -1}), 4 * len(c)),
        }
        for name, (fn, size) in calls.items():
            for _ in range(3):
                x = fn()
            if size is None:
                m = x[0] if isinstance(x[0], ps.Mesh) else x[0].to_mesh()
                size = m.vertices.nbytes + m.face_indices.nbytes
            del x
            before = used()
            for _ in range(20):
                x = fn()
                del x
            grown = used() - before
            self.assertLess(grown, max(3 * size, 32768), "%s: the heap grew by %d bytes over 20 calls" % (name, grown))


class Result(unittest.TestResult):
    def addSuccess(self, test):
        super().addSuccess(test)
        print("pass %s" % test._testMethodName, flush=True)

    def addFailure(self, test, err):
        super().addFailure(test, err)
        print("FAIL %s\n%s" % (test._testMethodName, "".join(traceback.format_exception(*err))), flush=True)

    def addError(self, test, err):
        super().addError(test, err)
        print("FAIL %s (error)\n%s" % (test._testMethodName, "".join(traceback.format_exception(*err))), flush=True)

    def addSkip(self, test, reason):
        super().addSkip(test, reason)
        print("skip %s: %s" % (test._testMethodName, reason), flush=True)


def main():
    shutil.rmtree(TMP, ignore_errors=True)
    os.makedirs(TMP)
    suite = unittest.TestSuite()
    loader = unittest.TestLoader()
    suite.addTests(loader.loadTestsFromTestCase(TestBinding))
    extra = os.path.join(HERE, "test_python_dask.py")
    if os.path.exists(extra):
        sys.path.insert(0, HERE)
        sys.modules.setdefault("test_python", sys.modules[__name__])  # one copy of this module
        import test_python_dask
        suite.addTests(loader.loadTestsFromModule(test_python_dask))
    res = Result()
    suite.run(res)
    failed = len(res.failures) + len(res.errors)
    skipped = len(res.skipped)
    passed = res.testsRun - failed - skipped
    print("%d passed, %d failed%s" % (passed, failed, ", %d skipped" % skipped if skipped else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
