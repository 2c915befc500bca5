#!/bin/sh
# Merges the working corpora of tests/fuzz/run.sh (build/fuzz/corpus_<target>) into the kept,
# minimized corpora tests/fuzz/corpus/<target>: libFuzzer's -merge=1 keeps the smallest set of
# inputs that covers every feature of both. run.sh starts every run from the kept corpus, so
# coverage found by one run is not lost to the next (a fresh clone has no build/).
# usage: sh tests/fuzz/minimize.sh [TARGET...]   (default: every target with a working corpus)
# Needs the binaries run.sh builds (build/fuzz/fuzz_<target>).
root=$(cd "$(dirname "$0")/../.." && pwd)
out=$root/build/fuzz
keep=$root/tests/fuzz/corpus
targets=${*:-"ply obj xyz las laz segtext geojson pipeline"}
status=0
for t in $targets; do
  bin=$out/fuzz_$t
  [ -d "$out/corpus_$t" ] || { echo "minimize $t: no working corpus (run tests/fuzz/run.sh first)"; continue; }
  [ -x "$bin" ] || { echo "minimize $t: $bin missing (run tests/fuzz/run.sh first)"; status=1; continue; }
  new=$keep/$t.new
  rm -rf "$new"
  mkdir -p "$new" "$keep/$t"
  maxlen=65536; [ "$t" = laz ] && maxlen=8192; [ "$t" = pipeline ] && maxlen=24576
  if "$bin" -merge=1 -max_len=$maxlen -rss_limit_mb=2048 -timeout=20 "$new" "$keep/$t" "$out/corpus_$t" \
      > "$out/minimize_$t.log" 2>&1; then
    rm -rf "$keep/$t"
    mv "$new" "$keep/$t"
    echo "minimize $t: $(ls "$keep/$t" | wc -l) inputs, $(cat "$keep/$t"/* | wc -c) bytes in tests/fuzz/corpus/$t"
  else
    rm -rf "$new"
    echo "minimize $t: merge failed (see $out/minimize_$t.log); kept corpus unchanged"
    status=1
  fi
done
exit $status
