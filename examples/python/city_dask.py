#!/usr/bin/env python3
"""city_dask.py: the tiles of a city reconstructed as tasks on a dask.distributed cluster.

    python3 city_dask.py DIR -o OUT.city.jsonl [SCHEDULER_ADDRESS] [--workers N] [--no-simplify]
                         [--no-classes] [--min-points N] [--epsg N] [--footprints FILE.geojson]
                         [--allow-cut] [--stats] [--quiet]

DIR is a tile directory made by `polysimp tile` (DIR/index.txt and DIR/tile_I_J.las). Each tile
is one task: a worker reads its LAS file and runs psimp_tile_reconstruct through the Python
binding (polysimp.py), returning the tile's CityJSONFeature lines. The lines of all tiles are
gathered, sorted by building id (byte order) after the CityJSONSeq header line and written to
OUT: the same bytes as `polysimp reconstruct-tiles DIR -o OUT` with the same options. As there,
buildings cut by a tile's overlap margin fail the run (no OUT) unless --allow-cut, which makes
them warnings and keeps, of two pieces with one id, the piece of the first tile in index order.

Without SCHEDULER_ADDRESS a LocalCluster of --workers processes (default 2, one thread each)
runs on this machine. With an address (e.g. tcp://10.0.0.5:8786) that cluster's workers run the
tasks: each needs NumPy, polysimp.py (sent by this script) and libpolysimp.so (POLYSIMP_LIB, or
next to polysimp.py as ../../build/libpolysimp.so), and must see DIR at the same path.

--stats prints "polysimp stage=tiles tiles=N buildings=N ms=F points=N cut=N worker_peak_kb=K
workers=W startup_ms=F worker_base_kb=K tasks_ms=F": ms from the cluster being ready to the
output written, startup_ms for starting (or connecting to) the cluster; worker_peak_kb is the
largest peak resident size of a worker process seen after a task (the whole worker: Python, dask
and the tile), worker_base_kb the smallest seen before a task (a worker with the binding loaded
and no tile yet); tasks_ms the tasks' own time (read and reconstruct), summed, and
worker_cpu_s their processor time, summed (which a loaded machine does not inflate).
"""
import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def read_index(directory):
    """DIR/index.txt as written by `polysimp tile` (format 1), strictly: a dict with origin, size,
    overlap, translate, scale, cells (ground filter and terrain cells; 0 0 when the index has no
    cells line) and tiles, a list of (file, x0, y0, x1, y1, points)."""
    path = os.path.join(directory, "index.txt")
    with open(path) as f:
        lines = f.read().split("\n")
    if lines and lines[-1] == "":
        lines.pop()

    shift = [0]  # 1 once the cells line is taken out: the file's line numbers of the lines after it

    def bad(k, what):
        raise ValueError("%s: line %d: %s" % (path, k + 1 + (shift[0] if k >= 6 else 0), what))

    heads = [("polysimp-tiles", 1), ("origin", 2), ("size", 1), ("overlap", 1), ("translate", 3), ("scale", 1),
             ("tiles", 1)]
    ix = {"cells": [0.0, 0.0]}
    if len(lines) > 6 and lines[6].startswith("cells "):  # optional, between scale and tiles
        words = lines[6].split()
        try:
            cells = [float(w) for w in words[1:]]
        except ValueError:
            cells = []
        if len(cells) != 2 or not all(0.0 < c < 1e9 for c in cells):
            bad(6, "expected 'cells G T' with 0 < G, T < 1e9")
        ix["cells"] = cells
        del lines[6]
        shift[0] = 1
    for k, (key, n) in enumerate(heads):
        words = lines[k].split() if k < len(lines) else []
        if len(words) != n + 1 or words[0] != key:
            bad(k, "expected '%s' and %d number(s)" % (key, n))
        try:
            vals = [float(w) for w in words[1:]]
        except ValueError:
            bad(k, "expected '%s' and %d number(s)" % (key, n))
        ix[key] = vals if n > 1 else vals[0]
    if ix["polysimp-tiles"] != 1:
        bad(0, "expected 'polysimp-tiles 1'")
    count = int(ix["tiles"])
    if count != ix["tiles"] or count <= 0 or len(lines) != len(heads) + count:
        bad(6, "'tiles %s' but %d tile lines" % (ix["tiles"], len(lines) - len(heads)))
    tiles = []
    for k in range(len(heads), len(lines)):
        w = lines[k].split()
        if len(w) != 6 or "/" in w[0]:
            bad(k, "expected 'FILE X0 Y0 X1 Y1 POINTS'")
        try:
            x0, y0, x1, y1 = (float(v) for v in w[1:5])
            pts = int(w[5])
        except ValueError:
            bad(k, "expected 'FILE X0 Y0 X1 Y1 POINTS'")
        if not (x0 < x1 and y0 < y1):
            bad(k, "empty core rectangle")
        tiles.append((w[0], x0, y0, x1, y1, pts))
    ix["tiles"] = tiles
    return ix


def tile_options(ix, args):
    """The options of psimp_tile_reconstruct, as `polysimp reconstruct-tiles` sets them."""
    opts = {"overlap": ix["overlap"], "size": ix["size"], "translate": ix["translate"],
            "min_points": args.min_points,
            "reconstruct": {"no_simplify": int(args.no_simplify),
                            "classes": {"no_classes": int(args.no_classes), "terrain_cell": ix["cells"][1],
                                        "ground": {"cell": ix["cells"][0]}}}}
    if args.epsg > 0:
        opts["reference_system"] = "https://www.opengis.net/def/crs/EPSG/0/%d" % args.epsg
    if getattr(args, "footprints", None):
        opts["footprints"] = os.path.abspath(args.footprints)
    return opts


def run_tile(directory, index, entry, opts, binding_dir):
    """One task: the tile's feature lines (bytes each) and its figures. Runs on a worker."""
    import resource
    if binding_dir not in sys.path:
        sys.path.insert(0, binding_dir)
    import polysimp
    t0, cpu0 = time.time(), time.process_time()
    base_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    name, x0, y0, x1, y1, _ = entry
    path = os.path.join(directory, name)
    if not os.path.exists(path):
        raise FileNotFoundError("tile %s: %s is not on this worker (%s); workers must see DIR at the same path"
                                % (name, path, os.uname().nodename))
    lines, rep = polysimp.tile_reconstruct(path, (x0, y0, x1, y1), **opts)
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return {"tile": name, "index": index, "lines": lines, "points": rep["points"], "cut": rep["cut"],
            "cut_first": rep["diag"]["message"] if rep["cut"] else "", "peak_kb": peak_kb, "base_kb": base_kb,
            "ms": (time.time() - t0) * 1000.0, "cpu_s": time.process_time() - cpu0}


def feature_id(line):
    head = b'{"type":"CityJSONFeature","id":"'
    if not line.startswith(head) or not line.endswith(b"\n"):
        raise ValueError("a malformed feature line: %r" % line[:80])
    end = line.index(b'"', len(head))
    return line[len(head):end]


def merge(header, results, allow_cut=False):
    """The city's sequence: the header, then every tile's lines by id (byte order). An id twice
    (two tiles wrote pieces of one cut building) is an error, or with allow_cut the piece of the
    tile first in index order is kept. Returns (bytes, features written, pieces dropped)."""
    keyed = []
    for r in results:
        keyed.extend((feature_id(ln), r["index"], ln, r["tile"]) for ln in r["lines"])
    keyed.sort(key=lambda t: (t[0], t[1]))
    kept, dropped = [], 0
    for t in keyed:
        if kept and kept[-1][0] == t[0]:
            if not allow_cut:
                raise ValueError("building %s written by two tiles (%s and %s)" % (t[0].decode(), kept[-1][3], t[3]))
            dropped += 1
            continue
        kept.append(t)
    return header + b"".join(t[2] for t in kept), len(kept), dropped


def main(argv=None):
    ap = argparse.ArgumentParser(description="Reconstruct a tile directory (polysimp tile) on dask.distributed.")
    ap.add_argument("dir", help="tile directory with index.txt")
    ap.add_argument("scheduler", nargs="?", help="scheduler address (default: a LocalCluster)")
    ap.add_argument("-o", dest="out", required=True, help="OUT.city.jsonl")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (2)")
    ap.add_argument("--no-simplify", action="store_true")
    ap.add_argument("--no-classes", action="store_true")
    ap.add_argument("--min-points", type=int, default=0, help="buildings of fewer building points skipped (0: 20)")
    ap.add_argument("--epsg", type=int, default=0)
    ap.add_argument("--footprints", help="GeoJSON footprints: one building per feature (workers read the file)")
    ap.add_argument("--allow-cut", action="store_true", help="buildings cut by the overlap margin are warnings")
    ap.add_argument("--stats", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if args.workers < 1 or args.min_points < 0:
        ap.error("--workers must be at least 1 and --min-points at least 0")

    sys.path.insert(0, HERE)
    import polysimp
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as e:
        sys.exit("city_dask.py: needs dask.distributed (Debian: apt-get install python3-dask python3-distributed): %s" % e)
    try:
        ix = read_index(args.dir)
    except (OSError, ValueError) as e:
        sys.exit("city_dask.py: %s" % e)
    opts = tile_options(ix, args)
    header = polysimp.cityjsonseq_header(**{k: v for k, v in opts.items()
                                            if k in ("translate", "reference_system")})
    directory = os.path.abspath(args.dir)

    t_start = time.time()
    cluster = None
    if args.scheduler:
        client = Client(args.scheduler)
        client.upload_file(os.path.join(HERE, "polysimp.py"))
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        client = Client(cluster)
    t0 = time.time()
    try:
        workers = len(client.scheduler_info()["workers"])
        futures = [client.submit(run_tile, directory, k, entry, opts, HERE, key="tile-%s" % entry[0], pure=False)
                   for k, entry in enumerate(ix["tiles"])]
        results = []
        for fut in as_completed(futures):
            try:
                r = fut.result()
            except Exception as e:  # noqa: BLE001 - named and fatal, as a failed tile of the CLI
                sys.exit("city_dask.py: tile %s failed: %s" % (fut.key[len("tile-"):], e))
            if r["cut"] and (not args.quiet or not args.allow_cut):
                print("city_dask.py: %stile %s: %d building(s) cut by the overlap margin (first %s): their models "
                      "may lack points; tile again with a larger --overlap" % (
                          "warning: " if args.allow_cut else "", r["tile"], r["cut"], r["cut_first"]), file=sys.stderr)
            results.append(r)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    cut = sum(r["cut"] for r in results)
    if cut and not args.allow_cut:
        sys.exit("city_dask.py: %d building(s) cut by the overlap margin (the tiles above): tile again with a larger "
                 "--overlap, or pass --allow-cut" % cut)
    try:
        text, features, dropped = merge(header, results, args.allow_cut)
    except ValueError as e:
        sys.exit("city_dask.py: %s" % e)
    if dropped and not args.quiet:
        print("city_dask.py: warning: %d piece(s) of cut buildings with an id already written by another tile: "
              "dropped" % dropped, file=sys.stderr)
    tmp = args.out + ".tmp%d" % os.getpid()
    with open(tmp, "wb") as f:
        f.write(text)
    os.replace(tmp, args.out)
    if args.stats:
        print("polysimp stage=tiles tiles=%d buildings=%d ms=%.1f points=%d cut=%d worker_peak_kb=%d workers=%d "
              "startup_ms=%.1f worker_base_kb=%d tasks_ms=%.1f worker_cpu_s=%.2f" % (
                  len(results), features, (time.time() - t0) * 1000.0, sum(r["points"] for r in results), cut,
                  max((r["peak_kb"] for r in results), default=0), workers, (t0 - t_start) * 1000.0,
                  min((r["base_kb"] for r in results), default=0), sum(r["ms"] for r in results),
                  sum(r["cpu_s"] for r in results)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
