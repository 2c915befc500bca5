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
    p = subprocess.run([sys.executable, CITY_DASK] + [str(a) for a in args], capture_output=True, text=True,
                       env=dict(os.environ, POLYSIMP_LIB=os.path.abspath(os.environ.get("POLYSIMP_LIB", ""))))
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
        results = [cd.run_tile(Tiles.dir, t, opts, os.path.dirname(CITY_DASK)) for t in ix["tiles"]]
        header = ps.cityjsonseq_header(translate=ix["translate"])
        text, n = cd.merge(header, results)
        self.assertEqual(text, tp.read(tp.tmp("cli.city.jsonl")))
        self.assertGreaterEqual(n, 20)
        self.assertEqual(sum(r["cut"] for r in results), 0)
        # a building written by two tiles is refused
        some = next(r for r in results if r["lines"])
        with self.assertRaisesRegex(ValueError, "written by two tiles"):
            cd.merge(header, results + [dict(some, tile="again")])

    @unittest.skipUnless(HAVE_DASK, NO_DASK)
    def test_local_cluster_equals_reconstruct_tiles(self):
        rc, out, err = city_dask(Tiles.dir, "-o", tp.tmp("dask.city.jsonl"), "--workers", 2, "--stats")
        self.assertEqual(rc, 0, err)
        self.assertEqual(tp.read(tp.tmp("dask.city.jsonl")), tp.read(tp.tmp("cli.city.jsonl")))
        self.assertRegex(out, r"polysimp stage=tiles tiles=9 buildings=\d+ ms=[0-9.]+ points=\d+ cut=0 "
                              r"worker_peak_kb=\d+ workers=2 startup_ms=[0-9.]+")

    @unittest.skipUnless(HAVE_DASK, NO_DASK)
    def test_scheduler_address(self):
        """A cluster started elsewhere (here: by this test), reached by its address."""
        from dask.distributed import LocalCluster
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            rc, out, err = city_dask(Tiles.dir, cluster.scheduler_address, "-o", tp.tmp("dask_ns.city.jsonl"),
                                     "--no-simplify", "--epsg", 32631)
        self.assertEqual(rc, 0, err)
        self.assertEqual(tp.read(tp.tmp("dask_ns.city.jsonl")), tp.read(tp.tmp("cli_ns.city.jsonl")))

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
