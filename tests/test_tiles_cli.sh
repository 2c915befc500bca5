#!/bin/sh
# tests/test_tiles_cli.sh - `polysimp tile` and `polysimp reconstruct-tiles` seen from outside:
# the same CityJSONSeq bytes for two tilings (with classes and without), for files split
# differently, and for every -j; each building once; the --stats line; bad index files and
# failed tiles are errors (exit status 1).
# usage: sh tests/test_tiles_cli.sh BUILD_DIR  (needs BUILD_DIR/polysimp and BUILD_DIR/make_scene)
b=${1:-build}
bin="$b/polysimp"
tmp="$b/tiles_cli_tmp"
rm -rf "$tmp"; mkdir -p "$tmp"
. "$(dirname "$0")/cli_lib.sh"
same() { if cmp -s "$2" "$3"; then ok "$1"; else bad "$1"; echo "  $2 and $3 differ"; fi; }

"$b/make_scene" "$tmp/town.las" --scene town --seed 7 --density 5 >/dev/null || bad make_scene

# two tilings: 60 m from the data's corner, 85 m from another origin
"$bin" tile "$tmp/town.las" -o "$tmp/a" --size 60 --quiet && ok tile_a || bad tile_a
"$bin" tile "$tmp/town.las" -o "$tmp/b" --size 85 --origin 17,23 --quiet && ok tile_b || bad tile_b
expect_line index_header "$tmp/a/index.txt" '^polysimp-tiles 1$'
expect_line index_translate "$tmp/a/index.txt" '^translate -?[0-9]+ -?[0-9]+ -?[0-9]+$'
expect_line index_tile_line "$tmp/a/index.txt" "^tile_0_0\.las -?$F -?$F -?$F -?$F $N\$"
expect_line index_cells "$tmp/a/index.txt" "^cells $F $F\$"
na=$(sed -n 's/^tiles \([0-9]*\)$/\1/p' "$tmp/a/index.txt"); nl=$(grep -c '\.las ' "$tmp/a/index.txt")
if [ -n "$na" ] && [ "$na" = "$nl" ] && [ "$na" -ge 6 ]; then ok index_count; else bad index_count; echo "  tiles $na, lines $nl"; fi

"$bin" reconstruct-tiles "$tmp/a" -o "$tmp/a1.city.jsonl" -j 1 --stats --quiet > "$tmp/stats" 2>"$tmp/err" && ok rtiles_a || { bad rtiles_a; cat "$tmp/err"; }
expect_line rtiles_stats "$tmp/stats" "^polysimp stage=tiles tiles=$na buildings=$N ms=$F( |\$)"
"$bin" reconstruct-tiles "$tmp/a" -o "$tmp/a2.city.jsonl" -j 2 --quiet 2>"$tmp/err" && ok rtiles_j2 || { bad rtiles_j2; cat "$tmp/err"; }
same rtiles_same_for_j "$tmp/a1.city.jsonl" "$tmp/a2.city.jsonl"
"$bin" reconstruct-tiles "$tmp/b" -o "$tmp/b.city.jsonl" -j 2 --quiet 2>"$tmp/err" && ok rtiles_b || { bad rtiles_b; cat "$tmp/err"; }
same rtiles_same_for_tilings "$tmp/a1.city.jsonl" "$tmp/b.city.jsonl"

# the input split into four files first (no overlap), then tiled from them
"$bin" tile "$tmp/town.las" -o "$tmp/parts" --size 100 --overlap 0 --quiet && ok tile_parts || bad tile_parts
"$bin" tile "$tmp"/parts/*.las -o "$tmp/c" --size 70 --quiet && ok tile_many_inputs || bad tile_many_inputs
"$bin" reconstruct-tiles "$tmp/c" -o "$tmp/c.city.jsonl" -j 2 --quiet 2>"$tmp/err" && ok rtiles_c || { bad rtiles_c; cat "$tmp/err"; }
same rtiles_same_for_file_split "$tmp/a1.city.jsonl" "$tmp/c.city.jsonl"

# without classes (the ground filter, terrain and height test run over each tile): the same
# bytes for two tilings whose overlap holds the filter's reach (half a building + pad + 40 m)
"$bin" tile "$tmp/town.las" -o "$tmp/na" --size 100 --overlap 97 --quiet && ok tile_na || bad tile_na
"$bin" tile "$tmp/town.las" -o "$tmp/nb" --size 130 --origin 17,23 --overlap 97 --quiet && ok tile_nb || bad tile_nb
"$bin" reconstruct-tiles "$tmp/na" -o "$tmp/na.city.jsonl" -j 2 --no-classes --quiet 2>"$tmp/err" && ok rtiles_na || { bad rtiles_na; cat "$tmp/err"; }
"$bin" reconstruct-tiles "$tmp/nb" -o "$tmp/nb.city.jsonl" -j 2 --no-classes --quiet 2>"$tmp/err" && ok rtiles_nb || { bad rtiles_nb; cat "$tmp/err"; }
same rtiles_same_without_classes "$tmp/na.city.jsonl" "$tmp/nb.city.jsonl"
if [ "$(grep -c CityJSONFeature "$tmp/na.city.jsonl")" -ge 15 ]; then ok rtiles_na_features; else bad rtiles_na_features; fi
# cells given (what sparse data needs for the same bytes): taken, and the same bytes again
"$bin" reconstruct-tiles "$tmp/na" -o "$tmp/nc.city.jsonl" -j 2 --no-classes --ground-cell 1.5 --terrain-cell 1.5 --quiet 2>"$tmp/err" && ok rtiles_cells || { bad rtiles_cells; cat "$tmp/err"; }
"$bin" reconstruct-tiles "$tmp/nb" -o "$tmp/nd.city.jsonl" -j 2 --no-classes --ground-cell 1.5 --terrain-cell 1.5 --quiet 2>"$tmp/err" && ok rtiles_cells_b || { bad rtiles_cells_b; cat "$tmp/err"; }
same rtiles_same_with_cells "$tmp/nc.city.jsonl" "$tmp/nd.city.jsonl"
if cmp -s "$tmp/na.city.jsonl" "$tmp/nc.city.jsonl"; then bad rtiles_cells_used; else ok rtiles_cells_used; fi
expect_fail rtiles_bad_cell "$bin" reconstruct-tiles "$tmp/na" -o "$tmp/x.city.jsonl" --terrain-cell -1

# the sequence: a CityJSON header first, then features, each id once, in id order
head -n 1 "$tmp/a1.city.jsonl" > "$tmp/head"
expect_line seq_header "$tmp/head" '^\{"type":"CityJSON","version":"2.0","transform":\{"scale":\[0.001,0.001,0.001\],"translate":\[-?[0-9]+,-?[0-9]+,-?[0-9]+\]\},"CityObjects":\{\},"vertices":\[\],"metadata":\{'
nb=$(sed -n 's/.* buildings=\([0-9]*\).*/\1/p' "$tmp/stats")
nf=$(grep -c '^{"type":"CityJSONFeature","id":"' "$tmp/a1.city.jsonl"); lines=$(wc -l < "$tmp/a1.city.jsonl")
if [ -n "$nb" ] && [ "$nb" = "$nf" ] && [ "$lines" -eq $((nf + 1)) ] && [ "$nf" -ge 15 ]; then ok seq_features; else bad seq_features; echo "  stats $nb, features $nf, lines $lines"; fi
sed -n 's/^{"type":"CityJSONFeature","id":"\([^"]*\)".*/\1/p' "$tmp/a1.city.jsonl" > "$tmp/ids"
LC_ALL=C sort -u "$tmp/ids" > "$tmp/ids_sorted"
same seq_ids_once_in_order "$tmp/ids" "$tmp/ids_sorted"
if command -v python3 >/dev/null 2>&1; then
  if python3 -c 'import json,sys
for l in open(sys.argv[1]): json.loads(l)' "$tmp/a1.city.jsonl"; then ok seq_json; else bad seq_json; fi
fi

# footprints: a footprint far from the points holds none (no building); a malformed file fails
printf '{"type":"Polygon","coordinates":[[[9000,9000],[9010,9000],[9010,9010],[9000,9000]]]}' > "$tmp/far.geojson"
"$bin" reconstruct-tiles "$tmp/a" -o "$tmp/fp.city.jsonl" --footprints "$tmp/far.geojson" --stats --quiet > "$tmp/stats" 2>"$tmp/err" && ok rtiles_footprints_far || { bad rtiles_footprints_far; cat "$tmp/err"; }
expect_line rtiles_footprints_none "$tmp/stats" "^polysimp stage=tiles tiles=$na buildings=0 "
printf '{"type":"Polygon",' > "$tmp/bad.geojson"
expect_fail rtiles_footprints_bad "$bin" reconstruct-tiles "$tmp/a" -o "$tmp/fp.city.jsonl" --footprints "$tmp/bad.geojson"

# errors: bad index files, a missing or broken tile, bad arguments
mkdir -p "$tmp/bad"
cp "$tmp/a/index.txt" "$tmp/bad/index.txt"; cp "$tmp"/a/*.las "$tmp/bad/"
sed 's/^size .*/size -3/' "$tmp/a/index.txt" > "$tmp/bad/index.txt"
expect_fail rtiles_bad_size "$bin" reconstruct-tiles "$tmp/bad" -o "$tmp/bad.city.jsonl"
if grep -q 'line 3' "$tmp/err"; then ok rtiles_bad_index_names_line; else bad rtiles_bad_index_names_line; cat "$tmp/err"; fi
sed 's/^cells .*/cells 0 -1/' "$tmp/a/index.txt" > "$tmp/bad/index.txt"
expect_fail rtiles_bad_cells "$bin" reconstruct-tiles "$tmp/bad" -o "$tmp/bad.city.jsonl"
grep -v '^cells ' "$tmp/a/index.txt" > "$tmp/bad/index.txt"
"$bin" reconstruct-tiles "$tmp/bad" -o "$tmp/nocells.city.jsonl" --quiet 2>"$tmp/err" && ok rtiles_index_without_cells || { bad rtiles_index_without_cells; cat "$tmp/err"; }
sed '$d' "$tmp/a/index.txt" > "$tmp/bad/index.txt"
expect_fail rtiles_index_short "$bin" reconstruct-tiles "$tmp/bad" -o "$tmp/bad.city.jsonl"
printf 'polysimp-tiles 2\n' > "$tmp/bad/index.txt"
expect_fail rtiles_index_version "$bin" reconstruct-tiles "$tmp/bad" -o "$tmp/bad.city.jsonl"
{ cat "$tmp/a/index.txt"; echo 'extra.las 0 0 1 1 5'; } > "$tmp/bad/index.txt"
expect_fail rtiles_index_long "$bin" reconstruct-tiles "$tmp/bad" -o "$tmp/bad.city.jsonl"
cp "$tmp/a/index.txt" "$tmp/bad/index.txt"
printf 'LASF broken' > "$tmp/bad/tile_1_1.las"
expect_fail rtiles_broken_tile "$bin" reconstruct-tiles "$tmp/bad" -o "$tmp/bad.city.jsonl" -j 2
if grep -q 'tile_1_1.las' "$tmp/err" && [ ! -e "$tmp/bad.city.jsonl" ] && [ -z "$(ls "$tmp"/bad.city.jsonl.part* 2>/dev/null)" ]; then
  ok rtiles_broken_tile_named_no_output; else bad rtiles_broken_tile_named_no_output; cat "$tmp/err"; fi
rm -f "$tmp/bad/tile_0_1.las"
expect_fail rtiles_missing_tile "$bin" reconstruct-tiles "$tmp/bad" -o "$tmp/bad.city.jsonl"
expect_fail rtiles_no_dir "$bin" reconstruct-tiles "$tmp/nowhere" -o "$tmp/x.city.jsonl"
expect_fail rtiles_no_out "$bin" reconstruct-tiles "$tmp/a"
expect_fail rtiles_bad_j "$bin" reconstruct-tiles "$tmp/a" -o "$tmp/x.city.jsonl" -j 0
expect_fail tile_missing_input "$bin" tile "$tmp/none.las" -o "$tmp/x"
expect_fail tile_bad_size "$bin" tile "$tmp/town.las" -o "$tmp/x" --size 0
expect_fail tile_bad_origin "$bin" tile "$tmp/town.las" -o "$tmp/x" --origin 3

# a too small overlap: an error naming the tiles and their cut buildings; --allow-cut: warnings
"$bin" tile "$tmp/town.las" -o "$tmp/thin" --size 60 --overlap 3 --quiet
expect_fail rtiles_thin_fails "$bin" reconstruct-tiles "$tmp/thin" -o "$tmp/thin.city.jsonl"
expect_line rtiles_thin_names "$tmp/err" 'tile tile_[0-9]+_[0-9]+\.las: [0-9]+ building\(s\) cut by the overlap margin \(first building_'
if [ ! -e "$tmp/thin.city.jsonl" ]; then ok rtiles_thin_no_output; else bad rtiles_thin_no_output; fi
"$bin" reconstruct-tiles "$tmp/thin" -o "$tmp/thin.city.jsonl" --allow-cut 2>"$tmp/err" >/dev/null && ok rtiles_thin_allow || { bad rtiles_thin_allow; cat "$tmp/err"; }
expect_line rtiles_thin_warning "$tmp/err" 'warning: tile tile_[0-9]+_[0-9]+\.las: [0-9]+ building\(s\) cut by the overlap margin'
sed -n 's/^{"type":"CityJSONFeature","id":"\([^"]*\)".*/\1/p' "$tmp/thin.city.jsonl" > "$tmp/ids"
if [ -z "$(LC_ALL=C sort "$tmp/ids" | uniq -d)" ] && [ -s "$tmp/ids" ]; then ok rtiles_thin_ids_once; else bad rtiles_thin_ids_once; fi

cli_summary
