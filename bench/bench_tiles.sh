#!/bin/sh
# bench/bench_tiles.sh - a generated city in tiles (issue 20 item 5): the time of generating it,
# of `polysimp tile`, and of `polysimp reconstruct-tiles` with one worker process and with two,
# the throughput (input points a second) and the peak memory of one worker. Prints key=value
# lines; asserts nothing. usage: sh bench/bench_tiles.sh BUILD_DIR (make bench-tiles)
#   BENCH_TILES_POINTS  points of the city (default 20000000): blocks of the town's make-up
#                       (make_scene --scene town --size B,B --offset X,Y), 4 x 4 of them side by
#                       side (the generator's time grows with points times objects)
#   BENCH_TILES_GRID    tiles along each side (default 4: 16 tiles, not aligned with the blocks)
#   BENCH_TILES_DIR     where the city and its tiles go (default BUILD_DIR/bench_tiles; about
#                       2 GB for 20 M points), kept for reruns: delete it to regenerate
b=${1:-build}
points=${BENCH_TILES_POINTS:-20000000}
grid=${BENCH_TILES_GRID:-4}
dir=${BENCH_TILES_DIR:-$b/bench_tiles}
bin="$b/polysimp"
blocks=4
mkdir -p "$dir"
# blocks of the town at density 10 hold about 10.8 points a square metre
block=$(awk -v p="$points" -v n="$blocks" 'BEGIN { printf "%d", sqrt(p / 10.6) / n + 1 }')
side=$((block * blocks))
size=$(awk -v s="$side" -v g="$grid" 'BEGIN { printf "%d", s / g + 3 }') # the data reach a metre past 0 and side
now() { date +%s.%N; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
city="$dir/city_$side"
if [ ! -e "$city/done" ]; then
  rm -rf "$city"; mkdir -p "$city"
  t0=$(now)
  for j in $(seq 0 $((blocks - 1))); do
    for i in $(seq 0 $((blocks - 1))); do
      "$b/make_scene" "$city/block_${i}_$j.las" --scene town --size "$block,$block" --offset "$((i * block)),$((j * block))" \
          --density 10 --seed $((1 + i + blocks * j)) > /dev/null || exit 1
    done
  done
  echo "bench_tiles stage=generate side_m=$side blocks=$((blocks * blocks)) s=$(secs "$t0" "$(now)")"
  touch "$city/done"
fi
t0=$(now)
rm -rf "$dir/tiles"
/usr/bin/time -f "%M" -o "$dir/tile_kb" "$bin" tile "$city"/block_*.las -o "$dir/tiles" --size "$size" --quiet || exit 1
t1=$(now)
n=$(awk '/^tiles /{print $2}' "$dir/tiles/index.txt")
in_points=$(awk 'NR > 7 { s += $6 } END { print s }' "$dir/tiles/index.txt")
points=$(for f in "$city"/block_*.las; do od -An -tu4 -j107 -N4 "$f"; done | awk '{ s += $1 } END { print s }')
echo "bench_tiles stage=tile side_m=$side tile_m=$size tiles=$n points=$points points_with_overlap=$in_points s=$(secs "$t0" "$t1") peak_kb=$(cat "$dir/tile_kb")"
for j in 1 2; do
  t0=$(now)
  "$bin" reconstruct-tiles "$dir/tiles" -o "$dir/city_j$j.city.jsonl" -j "$j" --stats --quiet > "$dir/stats_j$j" || exit 1
  t1=$(now)
  s=$(secs "$t0" "$t1")
  echo "bench_tiles stage=reconstruct-tiles j=$j s=$s $(sed 's/^polysimp stage=tiles //' "$dir/stats_j$j")" \
       "points_per_s=$(awk -v p="$points" -v s="$s" 'BEGIN { printf "%.0f", p / s }')" \
       "points_per_cpu_s=$(sed -n 's/.* worker_cpu_s=\([0-9.]*\).*/\1/p' "$dir/stats_j$j" | awk -v p="$points" '{ printf "%.0f", p / $1 }')"
done
if cmp -s "$dir/city_j1.city.jsonl" "$dir/city_j2.city.jsonl"; then echo "bench_tiles same_output_j1_j2=1"; else echo "bench_tiles same_output_j1_j2=0"; fi
# ---- Dask: examples/python/city_dask.py on the same tiles, a LocalCluster of 2 worker processes
# (one thread each). s is the wall time with the cluster's start; ms and startup_ms come from the
# script; worker_peak_kb is a worker process's whole peak (Python, NumPy, dask and its tiles).
py=""
for p in python3 /usr/bin/python3; do
  if "$p" -c 'import numpy, dask.distributed' >/dev/null 2>&1; then py=$p; break; fi
done
if [ -z "$py" ] || [ ! -f "$b/libpolysimp.so" ]; then
  echo "bench_tiles stage=dask skipped=1 (needs a python3 with NumPy, dask and distributed, and make python)"
else
  t0=$(now)
  POLYSIMP_LIB="$b/libpolysimp.so" "$py" "$(dirname "$0")/../examples/python/city_dask.py" "$dir/tiles" \
    -o "$dir/city_dask.city.jsonl" --workers 2 --stats --quiet > "$dir/stats_dask" || exit 1
  s=$(secs "$t0" "$(now)")
  echo "bench_tiles stage=dask $(sed 's/^polysimp stage=tiles //' "$dir/stats_dask") s=$s" \
       "points_per_s=$(awk -v p="$points" -v s="$s" 'BEGIN { printf "%.0f", p / s }')"
  if cmp -s "$dir/city_j1.city.jsonl" "$dir/city_dask.city.jsonl"; then echo "bench_tiles same_output_j1_dask=1"; else echo "bench_tiles same_output_j1_dask=0"; fi
fi
