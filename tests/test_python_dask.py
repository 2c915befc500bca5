"""tests/test_python_dask.py - tiles through the Python binding and examples/python/city_dask.py
on dask.distributed give the bytes of `polysimp reconstruct-tiles` on the same tiles.
Loaded by tests/test_python.py (same runner, same BUILD directory); the Dask tests are skipped
when dask or distributed is missing."""
import os
import subprocess
import sys
import unittest

import test_python as tp

ps = tp.ps
CITY_DASK = os.path.join(tp.HERE, "..", "examples", "python", "city_dask.py")
HAVE_DASK = True
try:
    import dask  # noqa: F401
    import distributed  # noqa: F401
except ImportError:
    HAVE_DASK = False
NO_DASK = "dask or distributed missing (Debian: apt-get install python3-dask python3-distributed)"


class Tiles:
    """A generated town (LAS with classes) cut into 9 tiles of 80 m, and the CLI's sequences."""
    done = False

    @classmethod
    def make(cls):
        if cls.done:
            return
        cls.dir = tp.tmp("tiles")
        tp.run("make_scene", tp.tmp("town.las"), "--scene", "town", "--seed", 7)
        tp.run("polysimp", "tile", tp.tmp("town.las"), "-o", cls.dir, "--size", 80, "--quiet")
        tp.run("polysimp", "reconstruct-tiles", cls.dir, "-o", tp.tmp("cli.city.jsonl"), "-j", 2, "--quiet")
        tp.run("polysimp", "reconstruct-tiles", cls.dir, "-o", tp.tmp("cli_ns.city.jsonl"), "--no-simplify",
               "--epsg", 32631, "--quiet")
        cls.done = True


def city_dask(*args):
    """city_dask.py's status and outputs; a run that does not end within 10 minutes is a hang and
    fails the test (subprocess.TimeoutExpired) instead of stalling the test run."""
    p = subprocess.run([sys.executable, CITY_DASK] + [str(a) for a in args], capture_output=True, text=True,
                       env=dict(os.environ, POLYSIMP_LIB=os.path.abspath(os.environ.get("POLYSIMP_LIB", ""))),
                       timeout=600)
    return p.returncode, p.stdout, p.stderr


class TestTiles(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        Tiles.make()

    def test_binding_tiles_equal_reconstruct_tiles(self):
        """psimp_tile_reconstruct through the binding, tile by tile in this process, merged by
        city_dask.merge: the CLI's bytes."""
        sys.path.insert(0, os.path.dirname(CITY_DASK))
        import city_dask as cd

        class Args:
            no_simplify, no_classes, min_points, epsg = False, False, 0, 0
        ix = cd.read_index(Tiles.dir)
        self.assertEqual(len(ix["tiles"]), 9)
        opts = cd.tile_options(ix, Args)
        results = [cd.run_tile(Tiles.dir, k, t, opts, os.path.dirname(CITY_DASK)) for k, t in enumerate(ix["tiles"])]
        header = ps.cityjsonseq_header(translate=ix["translate"])
        text, n, dropped = cd.merge(header, results)
        self.assertEqual(text, tp.read(tp.tmp("cli.city.jsonl")))
        self.assertGreaterEqual(n, 20)
        self.assertEqual((sum(r["cut"] for r in results), dropped), (0, 0))
        # a tile given as points (NumPy) and as its file: the same lines
        name, x0, y0, x1, y1, _ = ix["tiles"][0]
        from_points, _ = ps.tile_reconstruct(ps.read_points(os.path.join(Tiles.dir, name)), (x0, y0, x1, y1), **opts)
        self.assertEqual(from_points, results[0]["lines"])
        # a building written by two tiles is refused, or with allow_cut the first tile's piece kept
        some = next(r for r in results if r["lines"])
        other = dict(some, tile="again", index=len(results), lines=[ln.replace(b'"vertices":[', b'"vertices": [')
                                                                  for ln in some["lines"]])
        with self.assertRaisesRegex(ValueError, "written by two tiles"):
            cd.merge(header, results + [other])
        self.assertEqual(cd.merge(header, [other] + results, allow_cut=True), (text, n, len(some["lines"])))

    def test_footprints_equal_reconstruct_tiles(self):
        """--footprints (boxes around the buildings of the classified run): the tasks' lines,
        merged, are the bytes of reconstruct-tiles --footprints."""
        import json
        sys.path.insert(0, os.path.dirname(CITY_DASK))
        import city_dask as cd
        ix = cd.read_index(Tiles.dir)
        lines = tp.read(tp.tmp("cli.city.jsonl")).split(b"\n")
        head = json.loads(lines[0])
        scale, tr = head["transform"]["scale"], head["transform"]["translate"]
        feats = []
        for ln in lines[1:7]:
            v = json.loads(ln)["vertices"]
            xs = [p[0] * scale[0] + tr[0] for p in v]
            ys = [p[1] * scale[1] + tr[1] for p in v]
            x0, y0, x1, y1 = min(xs) - 0.5, min(ys) - 0.5, max(xs) + 0.5, max(ys) + 0.5
            feats.append({"type": "Feature", "id": "fp%d" % len(feats), "properties": {"n": len(feats)},
                          "geometry": {"type": "Polygon",
                                       "coordinates": [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]}})
        path = tp.tmp("boxes.geojson")
        with open(path, "w") as f:
            json.dump({"type": "FeatureCollection", "features": feats}, f)

        class Args:
            no_simplify, no_classes, min_points, epsg, footprints = False, False, 0, 0, path
        opts = cd.tile_options(ix, Args)
        results = [cd.run_tile(Tiles.dir, k, t, opts, os.path.dirname(CITY_DASK)) for k, t in enumerate(ix["tiles"])]
        text, n, _ = cd.merge(ps.cityjsonseq_header(translate=ix["translate"]), results)
        tp.run("polysimp", "reconstruct-tiles", Tiles.dir, "-o", tp.tmp("cli_fp.city.jsonl"), "--footprints", path,
               "--quiet")
        self.assertEqual(text, tp.read(tp.tmp("cli_fp.city.jsonl")))
        self.assertEqual(n, len(feats))
        self.assertIn(b'"id":"fp0"', text)

    @unittest.skipUnless(HAVE_DASK, NO_DASK)
    def test_local_cluster_equals_reconstruct_tiles(self):
        rc, out, err = city_dask(Tiles.dir, "-o", tp.tmp("dask.city.jsonl"), "--workers", 2, "--stats")
        self.assertEqual(rc, 0, err)
        self.assertEqual(tp.read(tp.tmp("dask.city.jsonl")), tp.read(tp.tmp("cli.city.jsonl")))
        self.assertRegex(out, r"polysimp stage=tiles tiles=9 buildings=\d+ ms=[0-9.]+ points=\d+ cut=0 "
                              r"worker_peak_kb=\d+ workers=2 startup_ms=[0-9.]+ worker_base_kb=\d+ tasks_ms=[0-9.]+ "
                              r"worker_cpu_s=[0-9.]+$")


@unittest.skipUnless(HAVE_DASK, NO_DASK)
class TestDaskCluster(unittest.TestCase):
    """A cluster started elsewhere (here: by the test), reached by its address."""

    @classmethod
    def setUpClass(cls):
        Tiles.make()
        from dask.distributed import LocalCluster
        cls.cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")

    @classmethod
    def tearDownClass(cls):
        cls.cluster.close()

    def test_scheduler_address(self):
        rc, out, err = city_dask(Tiles.dir, self.cluster.scheduler_address, "-o", tp.tmp("dask_ns.city.jsonl"),
                                 "--no-simplify", "--epsg", 32631)
        self.assertEqual(rc, 0, err)
        self.assertEqual(tp.read(tp.tmp("dask_ns.city.jsonl")), tp.read(tp.tmp("cli_ns.city.jsonl")))

    def test_failing_tile(self):
        """A tile that cannot be read fails its task: the run ends with an error naming the tile,
        leaves no output, and the cluster runs the next job as before (no hang, no stuck task)."""
        import shutil
        broken = tp.tmp("broken_tiles")
        shutil.rmtree(broken, ignore_errors=True)
        shutil.copytree(Tiles.dir, broken)
        with open(os.path.join(broken, "index.txt")) as f:
            victim = [ln.split()[0] for ln in f.read().split("\n") if ln.split()[:1] and ln.split()[0].endswith(".las")][0]
        with open(os.path.join(broken, victim), "r+b") as f:
            f.truncate(300)  # inside the first point records: the LAS reader refuses it
        out = tp.tmp("broken.city.jsonl")
        rc, _, err = city_dask(broken, self.cluster.scheduler_address, "-o", out, "--no-simplify", "--epsg", 32631)
        self.assertNotEqual(rc, 0)
        self.assertIn("tile %s failed" % victim, err)
        self.assertFalse(os.path.exists(out))
        rc, _, err = city_dask(Tiles.dir, self.cluster.scheduler_address, "-o", out, "--no-simplify", "--epsg", 32631)
        self.assertEqual(rc, 0, err)
        self.assertEqual(tp.read(out), tp.read(tp.tmp("cli_ns.city.jsonl")))

    def test_cut_buildings(self):
        """A too small overlap: an error naming the tiles, no output; --allow-cut: the CLI's bytes."""
        thin = tp.tmp("thin")
        tp.run("polysimp", "tile", tp.tmp("town.las"), "-o", thin, "--size", 60, "--overlap", 3, "--quiet")
        out = tp.tmp("thin_dask.city.jsonl")
        rc, _, err = city_dask(thin, self.cluster.scheduler_address, "-o", out)
        self.assertNotEqual(rc, 0)
        self.assertRegex(err, r"tile tile_\d+_\d+\.las: \d+ building\(s\) cut by the overlap margin \(first building_")
        self.assertFalse(os.path.exists(out))
        rc, _, err = city_dask(thin, self.cluster.scheduler_address, "-o", out, "--allow-cut")
        self.assertEqual(rc, 0, err)
        self.assertIn("warning: tile", err)
        tp.run("polysimp", "reconstruct-tiles", thin, "-o", tp.tmp("thin_cli.city.jsonl"), "--allow-cut", "--quiet")
        self.assertEqual(tp.read(out), tp.read(tp.tmp("thin_cli.city.jsonl")))

    def test_bad_directory(self):
        rc, out, err = city_dask(tp.tmp("no_such_dir"), "-o", tp.tmp("x.city.jsonl"))
        self.assertNotEqual(rc, 0)
        self.assertIn("index.txt", err)
        os.makedirs(tp.tmp("bad_tiles"), exist_ok=True)
        with open(tp.tmp("bad_tiles/index.txt"), "w") as f:
            f.write("polysimp-tiles 1\norigin 0 0\nsize 80\noverlap 57\ntranslate 0 0 0\nscale 0.001\ntiles 2\n"
                    "tile_0_0.las 0 0 80 80 10\n")
        rc, out, err = city_dask(tp.tmp("bad_tiles"), "-o", tp.tmp("x.city.jsonl"))
        self.assertNotEqual(rc, 0)
        self.assertIn("line 7", err)
        self.assertFalse(os.path.exists(tp.tmp("x.city.jsonl")))
