#!/bin/sh
# tests/test_cli.sh - the command-line contract seen from outside: the exact --stats lines of
# every subcommand, outputs written, and bad input giving exit status 1 (never a crash).
# usage: sh tests/test_cli.sh BUILD_DIR  (needs BUILD_DIR/polysimp, BUILD_DIR/make_scene and
# BUILD_DIR/tests/reconstruct_driver)
b=${1:-build}
bin="$b/polysimp"
tmp="$b/cli_tmp"
rm -rf "$tmp"; mkdir -p "$tmp"
. "$(dirname "$0")/cli_lib.sh"

cat > "$tmp/seg.txt" <<'SEG'
# an L-shaped outline with an inner roof line, slightly noisy
0 0 20 0.05
20.02 0 20 10
20 10 10 10.03   # trailing comment
10 10 10 20

10 20 0 20
0 20 0.03 0
5 0 5 20
SEG
"$bin" partition "$tmp/seg.txt" -o "$tmp/p.svg" --stats --quiet > "$tmp/stats" 2>"$tmp/err"
expect_line partition_kinetic_stats "$tmp/stats" "^polysimp stage=kinetic segments=7 lines=$N vertices=$N edges=$N polygons=$N ms=$F( |\$)"
expect_line partition_simplify_stats "$tmp/stats" "^polysimp stage=simplify lines_in=$N lines_out=$N vertices_out=$N polygons_in=$N polygons_out=$N orthogonal_pairs=$N iterations=$N ms=$F( |\$)"
if grep -q '^<svg' "$tmp/p.svg" && tail -c 20 "$tmp/p.svg" | grep -q '</svg>'; then ok partition_svg; else bad partition_svg; fi
"$bin" partition "$tmp/seg.txt" -o "$tmp/p.obj" --no-simplify --stats --quiet > "$tmp/stats" 2>"$tmp/err"
faces=$(grep -c '^f ' "$tmp/p.obj"); polys=$(sed -n 's/.*polygons=\([0-9]*\).*/\1/p' "$tmp/stats")
if [ -n "$polys" ] && [ "$faces" = "$polys" ] && ! grep -q 'stage=simplify' "$tmp/stats"; then ok partition_obj_no_simplify; else bad partition_obj_no_simplify; echo "  faces $faces polygons $polys"; fi
"$bin" partition "$tmp/seg.txt" -o "$tmp/p.txt" --crossings 1 --quiet 2>"$tmp/err"
if [ "$(grep -c . "$tmp/p.txt")" -gt 10 ] && awk 'NF != 4 { exit 1 }' "$tmp/p.txt"; then ok partition_txt; else bad partition_txt; fi
"$bin" partition "$tmp/seg.txt" -o "$tmp/steps.svg" --svg-steps "$tmp/step" --quiet 2>"$tmp/err"
if ls "$tmp"/step_*.svg >/dev/null 2>&1; then ok partition_svg_steps; else bad partition_svg_steps; fi

printf '0 0 1 1\n0 0 1 banana\n' > "$tmp/bad.txt"
expect_fail partition_bad_line "$bin" partition "$tmp/bad.txt" -o "$tmp/x.svg"
if grep -q '2' "$tmp/err"; then ok partition_bad_line_number; else bad partition_bad_line_number; fi
printf '0 0 1 nan\n' > "$tmp/nan.txt"
expect_fail partition_nan "$bin" partition "$tmp/nan.txt" -o "$tmp/x.svg"
expect_fail partition_missing_file "$bin" partition "$tmp/does_not_exist.txt" -o "$tmp/x.svg"
expect_fail partition_bad_option "$bin" partition "$tmp/seg.txt" -o "$tmp/x.svg" --lambda1 abc
expect_fail partition_unknown_option "$bin" partition "$tmp/seg.txt" -o "$tmp/x.svg" --frobnicate
expect_fail partition_bad_extension "$bin" partition "$tmp/seg.txt" -o "$tmp/x.png"
expect_fail unknown_subcommand "$bin" frobnicate

cat > "$tmp/gc.txt" <<'GC'
# three nodes, two labels
nodes 3 labels 2 edges 2
0 5
5 0
1 1.5
0 2 3
1 2 3
GC
"$bin" graphcut "$tmp/gc.txt" -o "$tmp/labels.txt" --stats > "$tmp/stats" 2>"$tmp/err"
expect_line graphcut_stats "$tmp/stats" "^polysimp stage=graphcut nodes=3 labels=2 edges=2 energy_before=$F energy_after=$F ms=$F( |\$)"
if [ "$(grep -c . "$tmp/labels.txt")" = 3 ]; then ok graphcut_labels; else bad graphcut_labels; fi
printf 'nodes 4000000000 labels 8 edges 1\n0 1\n' > "$tmp/gc_bad.txt"
expect_fail graphcut_lying_header "$bin" graphcut "$tmp/gc_bad.txt"

"$b/make_scene" "$tmp/scene.ply" --seed 3 --buildings 2 > /dev/null 2>&1
"$bin" planes "$tmp/scene.ply" -o "$tmp/planes.ply" --stats > "$tmp/stats" 2>"$tmp/err"
expect_line planes_stats "$tmp/stats" "^polysimp stage=planes points=$N planes=$N unassigned=$N ms=$F( |\$)"
if head -c 3 "$tmp/planes.ply" | grep -q ply; then ok planes_ply; else bad planes_ply; fi
"$bin" segments "$tmp/scene.ply" -o "$tmp/segs.txt" --svg "$tmp/segs.svg" --stats > "$tmp/stats" 2>"$tmp/err"
expect_line segments_stats "$tmp/stats" "^polysimp stage=segments segments=$N ms=$F( |\$)"
"$bin" partition "$tmp/segs.txt" -o "$tmp/segs_part.svg" --quiet 2>"$tmp/err"
if [ $? -eq 0 ]; then ok segments_feed_partition; else bad segments_feed_partition; head -3 "$tmp/err"; fi
"$bin" reconstruct "$tmp/scene.ply" -o "$tmp/city.obj" --svg "$tmp/city" --stats --quiet > "$tmp/stats" 2>"$tmp/err"
for st in "planes points=$N planes=$N unassigned=$N ms=$F" "segments segments=$N ms=$F" \
          "kinetic segments=$N lines=$N vertices=$N edges=$N polygons=$N ms=$F" \
          "simplify lines_in=$N lines_out=$N vertices_out=$N polygons_in=$N polygons_out=$N orthogonal_pairs=$N iterations=$N ms=$F" \
          "lift cells=$N labels=$N faces=$N vertices=$N ms=$F" "total faces=$N ms=$F peak_kb=$N"; do
  expect_line "reconstruct_$(echo "$st" | cut -d' ' -f1)_stats" "$tmp/stats" "^polysimp stage=$st( |\$)"
done
if grep -q '^f ' "$tmp/city.obj" && [ -s "$tmp/city_before.svg" ] && [ -s "$tmp/city_after.svg" ]; then ok reconstruct_outputs; else bad reconstruct_outputs; fi
"$bin" reconstruct "$tmp/scene.ply" -o "$tmp/city.city.json" 2>"$tmp/err"
# stderr is a file here, not a terminal: no progress, nothing at all on success
if [ ! -s "$tmp/err" ]; then ok progress_not_in_logs; else bad progress_not_in_logs; head -c 300 "$tmp/err"; echo; fi
if grep -q '"CityJSON"' "$tmp/city.city.json" && grep -q 'RoofSurface' "$tmp/city.city.json"; then ok reconstruct_cityjson; else bad reconstruct_cityjson; fi
"$bin" ground "$tmp/scene.ply" -o "$tmp/ground.ply" --ascii --stats --quiet > "$tmp/stats" 2>"$tmp/err"
expect_line ground_stats "$tmp/stats" "^polysimp stage=ground points=$N ground=$N ms=$F\$"
pts=$(sed -n 's/.*points=\([0-9]*\).*/\1/p' "$tmp/stats"); gr=$(sed -n 's/.*ground=\([0-9]*\).*/\1/p' "$tmp/stats")
rows=$(sed '1,/^end_header/d' "$tmp/ground.ply" | awk '$4 == 1 || $4 == 2' | wc -l)
g2=$(sed '1,/^end_header/d' "$tmp/ground.ply" | awk '$4 == 2' | wc -l)
if grep -q '^property uchar classification' "$tmp/ground.ply" && [ "$rows" -eq "$pts" ] && [ "$g2" -eq "$gr" ] && [ "$gr" -gt 0 ] && [ "$gr" -lt "$pts" ]; then ok ground_ply; else bad ground_ply; echo "  points $pts ground $gr rows $rows"; fi
# a LAS 1.2 file of three points (format 0): classes 2, 6 and 1
las3() {
  printf 'LASF'; head -c 20 /dev/zero; printf '\001\002'; head -c 68 /dev/zero
  printf '\343\000\343\000\000\000\000\000\000\000\000\024\000\003\000\000\000'; head -c 20 /dev/zero
  for k in 1 2 3; do printf '\000\000\000\000\000\000\360\077'; done; head -c 72 /dev/zero
  printf '\000\000\000\000\000\000\000\000\000\000\000\000\000\000\000\002\000\000\000\000'
  printf '\001\000\000\000\000\000\000\000\005\000\000\000\000\000\000\006\000\000\000\000'
  printf '\000\000\000\000\001\000\000\000\000\000\000\000\000\000\000\001\000\000\000\000'
}
las3 > "$tmp/three.las"
"$bin" ground "$tmp/three.las" -o "$tmp/three.ply" --ascii --stats --quiet > "$tmp/stats" 2>"$tmp/err"
if grep -q '^polysimp stage=ground points=3 ground=1 ' "$tmp/stats" && [ "$(sed '1,/^end_header/d' "$tmp/three.ply" | awk '{printf "%s%s", $4, " "}')" = "2 1 1 " ]; then ok ground_file_classes; else bad ground_file_classes; cat "$tmp/stats" "$tmp/err" | head -5; fi
"$bin" ground "$tmp/three.las" -o "$tmp/three.ply" --no-classes --stats --quiet > "$tmp/stats" 2>"$tmp/err"
expect_line ground_no_classes "$tmp/stats" "^polysimp stage=ground points=3 ground=$N ms=$F\$"
expect_fail ground_no_output "$bin" ground "$tmp/scene.ply" --quiet
expect_fail ground_bad_extension "$bin" ground "$tmp/scene.ply" -o "$tmp/g.obj" --quiet
expect_fail ground_bad_cell "$bin" ground "$tmp/scene.ply" -o "$tmp/g.ply" --cell -1 --quiet
expect_fail ground_missing_input "$bin" ground "$tmp/none.ply" -o "$tmp/g.ply" --quiet
printf '' > "$tmp/empty.xyz"
expect_fail ground_empty_input "$bin" ground "$tmp/empty.xyz" -o "$tmp/g.ply" --quiet
printf 'ply\nformat binary_little_endian 1.0\nelement vertex 100000000\nproperty float x\nend_header\n' > "$tmp/lie.ply"
expect_fail reconstruct_truncated_ply "$bin" reconstruct "$tmp/lie.ply" -o "$tmp/x.obj" --quiet
printf 'LASF' > "$tmp/x.laz"
expect_fail reconstruct_truncated_laz "$bin" reconstruct "$tmp/x.laz" -o "$tmp/x.obj" --quiet
if grep -q 'LAS' "$tmp/err"; then ok laz_message; else bad laz_message; fi
# a real LAZ file (tests/data) reads like a LAS one
if [ -f tests/data/autzen_trim.laz ]; then
  "$bin" planes tests/data/autzen_trim.laz -o "$tmp/laz_planes.ply" --stats --quiet >"$tmp/laz_stats" 2>&1
  expect_line planes_laz "$tmp/laz_stats" "^polysimp stage=planes points=110000 planes=$N "
  # its GeoTIFF keys say feet: the run is in metres, the mesh in the file's feet
  "$bin" reconstruct tests/data/autzen_trim.laz -o "$tmp/laz_rec.obj" --stats --quiet >"$tmp/laz_stats" 2>&1
  expect_line reconstruct_laz_feet "$tmp/laz_stats" "^polysimp stage=classes .* unit_metres=0.3048 z_unit_metres=0.3048\$"
  if grep -Eq '^v 63[5-7][0-9]{3}[.]' "$tmp/laz_rec.obj"; then ok reconstruct_laz_mesh_feet; else bad reconstruct_laz_mesh_feet; fi
  "$bin" reconstruct tests/data/autzen_trim.laz -o "$tmp/laz_rec1.obj" --unit-metres 1 --stats --quiet >"$tmp/laz_stats" 2>&1
  expect_line reconstruct_laz_unit_given "$tmp/laz_stats" "^polysimp stage=classes .* ms=$F\$"
  expect_fail reconstruct_bad_unit "$bin" reconstruct tests/data/autzen_trim.laz -o "$tmp/x.obj" --unit-metres -2 --quiet
fi

# point roles: a generated airborne tile with classes and returns (LAS), with and without its classes
"$b/make_scene" "$tmp/town.las" --scene house-tree --seed 3 2>"$tmp/err"
"$bin" reconstruct "$tmp/town.las" -o "$tmp/town.obj" --stats --quiet > "$tmp/stats" 2>"$tmp/err"
expect_line reconstruct_classes_stats "$tmp/stats" "^polysimp stage=classes ground_from=classes buildings_from=classes ground_classes=2 building_classes=6 ignore_classes=[0-9,]+ ground=$N building=$N other=$N ignored=$N vegetation=0 terrain_cell=$F terrain_rms=$F ms=$F\$"
expect_line reconstruct_total_solids "$tmp/stats" "^polysimp stage=total faces=$N ms=$F peak_kb=$N buildings=1 valid_solids=1\$"
"$bin" reconstruct "$tmp/town.las" -o "$tmp/town.obj" --no-classes --stats --quiet > "$tmp/stats" 2>"$tmp/err"
expect_line reconstruct_no_classes "$tmp/stats" "^polysimp stage=classes ground_from=filter buildings_from=height ground_classes=none building_classes=none "
expect_line reconstruct_no_classes_total "$tmp/stats" "^polysimp stage=total faces=$N ms=$F peak_kb=$N buildings=1 valid_solids=1\$"
"$bin" reconstruct "$tmp/town.las" -o "$tmp/town.obj" --ground-classes 2,9 --building-classes 6 --ignore-classes none --stats --quiet > "$tmp/stats" 2>"$tmp/err"
expect_line reconstruct_class_lists "$tmp/stats" "^polysimp stage=classes .* ignore_classes=none ground=$N building=$N other=$N ignored=0 "
expect_fail reconstruct_absent_class "$bin" reconstruct "$tmp/town.las" -o "$tmp/x.obj" --building-classes 17 --quiet
if grep -q 'classes present: ' "$tmp/err"; then ok absent_class_message; else bad absent_class_message; cat "$tmp/err"; fi
expect_fail reconstruct_bad_class_list "$bin" reconstruct "$tmp/town.las" -o "$tmp/x.obj" --ground-classes 2,x --quiet
expect_fail reconstruct_class_out_of_range "$bin" reconstruct "$tmp/town.las" -o "$tmp/x.obj" --ignore-classes 300 --quiet
expect_fail reconstruct_classes_no_classification "$bin" reconstruct "$tmp/scene.ply" -o "$tmp/x.obj" --ground-classes 2 --quiet
# the command line's stats lines (from psimp_reconstruct's stage callback) say what the library
# reports for the same run (the same planes, rejected planes, faces and buildings)
same_as_library() { # name cloud [--no-classes]
  name=$1; shift
  "$bin" reconstruct "$@" -o "$tmp/same.obj" --stats --quiet > "$tmp/same_stats" 2>"$tmp/err"
  cli=$(sed -n 's/^polysimp stage=planes .*planes=\([0-9]*\) unassigned=.* rejected=\([0-9]*\) .*/planes=\1 rejected=\2/p;
                s/^polysimp stage=total faces=\([0-9]*\) .* \(buildings=[0-9]* valid_solids=[0-9]*\)$/faces=\1 \2/p' "$tmp/same_stats" | tr '\n' ' ')
  lib=$("$b/tests/reconstruct_driver" "$@" 2>>"$tmp/err")
  if [ -n "$lib" ] && [ "$cli" = "$lib " ]; then ok "$name"; else bad "$name"; echo "  cli: $cli"; echo "  lib: $lib"; fi
}
same_as_library cli_as_library_ply "$tmp/scene.ply"
same_as_library cli_as_library_las "$tmp/town.las"
same_as_library cli_as_library_no_classes "$tmp/town.las" --no-classes
"$b/make_scene" "$tmp/tree.ply" --scene tree --seed 3 2>"$tmp/err" # x y z alone: crowns the canopy test drops
same_as_library cli_as_library_crowns "$tmp/tree.ply"
# footprints: a malformed file (line and byte in the message), footprints away from the points
printf '{"type": "FeatureCollection",\n "features": [,]}' > "$tmp/bad.geojson"
expect_fail reconstruct_footprints_malformed "$bin" reconstruct "$tmp/town.las" -o "$tmp/x.obj" --footprints "$tmp/bad.geojson" --quiet
if grep -q 'line 2, byte 44' "$tmp/err"; then ok footprints_malformed_message; else bad footprints_malformed_message; cat "$tmp/err"; fi
printf '{"type": "Feature", "id": "far", "geometry": {"type": "Polygon", "coordinates": [[[-1e6, -1e6], [-1e6 , -999990], [-999990, -1e6], [-1e6, -1e6]]]}}' > "$tmp/far.geojson"
expect_fail reconstruct_footprints_far "$bin" reconstruct "$tmp/town.las" -o "$tmp/x.obj" --footprints "$tmp/far.geojson" --quiet
if grep -q 'coordinate system' "$tmp/err"; then ok footprints_far_message; else bad footprints_far_message; cat "$tmp/err"; fi
expect_fail reconstruct_footprints_missing "$bin" reconstruct "$tmp/town.las" -o "$tmp/x.obj" --footprints "$tmp/none.geojson" --quiet

# one option vocabulary: the same names and checks in every subcommand, the old spellings aliases
"$bin" planes "$tmp/scene.ply" -o "$tmp/v1.ply" --plane-distance 0.08 --min-region 40 --quiet 2>"$tmp/err"
"$bin" planes "$tmp/scene.ply" -o "$tmp/v2.ply" --distance 0.08 --min-size 40 --quiet 2>"$tmp/err"
if [ -s "$tmp/v1.ply" ] && cmp -s "$tmp/v1.ply" "$tmp/v2.ply"; then ok vocabulary_planes_aliases; else bad vocabulary_planes_aliases; fi
"$bin" segments "$tmp/scene.ply" -o "$tmp/v1.txt" --min-segment 1.5 --no-outlines --plane-angle 20 --quiet 2>"$tmp/err"
"$bin" segments "$tmp/scene.ply" -o "$tmp/v2.txt" --min-length 1.5 --no-boundaries --angle 20 --quiet 2>"$tmp/err"
if [ -s "$tmp/v1.txt" ] && cmp -s "$tmp/v1.txt" "$tmp/v2.txt"; then ok vocabulary_segments_aliases; else bad vocabulary_segments_aliases; fi
"$bin" partition "$tmp/seg.txt" -o "$tmp/v1.txt" --box-margin 3 --quiet 2>"$tmp/err"
"$bin" partition "$tmp/seg.txt" -o "$tmp/v2.txt" --margin 3 --quiet 2>"$tmp/err"
if [ -s "$tmp/v1.txt" ] && cmp -s "$tmp/v1.txt" "$tmp/v2.txt"; then ok vocabulary_partition_aliases; else bad vocabulary_partition_aliases; fi
for sub in planes segments reconstruct; do
  case $sub in planes) out="$tmp/x.ply" ;; segments) out="$tmp/x.txt" ;; *) out="$tmp/x.obj" ;; esac
  expect_fail "vocabulary_k_$sub" "$bin" $sub "$tmp/scene.ply" -o "$out" --k 2 --quiet
  if grep -q 'from 3 to 64' "$tmp/err"; then ok "vocabulary_k_message_$sub"; else bad "vocabulary_k_message_$sub"; cat "$tmp/err"; fi
  expect_fail "vocabulary_angle_$sub" "$bin" $sub "$tmp/scene.ply" -o "$out" --plane-angle 95 --quiet
done
expect_fail vocabulary_alpha_partition "$bin" partition "$tmp/seg.txt" -o "$tmp/x.svg" --alpha-max 50
expect_fail vocabulary_alpha_reconstruct "$bin" reconstruct "$tmp/scene.ply" -o "$tmp/x.obj" --alpha-max 50 --quiet
if "$bin" graphcut "$tmp/gc.txt" -o "$tmp/l1.txt" --quiet 2>"$tmp/err" && "$bin" graphcut "$tmp/gc.txt" -o "$tmp/l2.txt" --progress 2>"$tmp/err" &&
   cmp -s "$tmp/l1.txt" "$tmp/l2.txt"; then ok vocabulary_graphcut_quiet; else bad vocabulary_graphcut_quiet; fi

cli_summary
