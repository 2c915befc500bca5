#!/bin/sh
# Builds each libFuzzer target against polysimp.h and runs it for SECONDS seconds.
# usage: sh tests/fuzz/run.sh SECONDS [TARGET...]   (targets: ply obj xyz las laz segtext geojson pipeline;
#   default all)
# env: PSIMP_HDR_DIR = directory of polysimp.h (default: the repository root).
# Corpora live in build/fuzz/corpus_<target>, seeded from generated files and from the kept,
# minimized corpus tests/fuzz/corpus/<target> (tests/fuzz/minimize.sh refreshes it); crashes are saved as
# build/fuzz/crash_<target>-* (crash, leak, timeout, oom; "slow-unit" files are reported apart:
# on a loaded machine they are usually scheduling stalls, re-run them to check).
# Prints "fuzz_<target>: executions=N crashes=K slow_units=S" per target.
secs=${1:-60}
[ $# -gt 0 ] && shift
root=$(cd "$(dirname "$0")/../.." && pwd)
hdr=${PSIMP_HDR_DIR:-$root}
out=$root/build/fuzz
targets=${*:-"ply obj xyz las laz segtext geojson pipeline"}
mkdir -p "$out"
seeds=$out/seeds_$$   # per run, so that two runs at once do not race
cc -std=c99 -O1 -g -I"$root/tests" "$root/tests/fuzz/seeds.c" -o "$seeds.bin" && "$seeds.bin" "$seeds" || exit 1
# LAZ seeds are cut from the real file in tests/data (the coder has no hand-written form)
mkdir -p "$seeds/laz"
cc -std=c99 -O1 -g -I"$hdr" -I"$root/tests" "$root/tests/fuzz/laz_seeds.c" -o "$seeds.laz" -lm &&
    "$seeds.laz" "$root/tests/data/autzen_trim.laz" "$seeds/laz" || exit 1
status=0
for t in $targets; do
  bin=$out/fuzz_$t
  clang -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -I"$hdr" -I"$root/tests" -I"$root/examples" \
      "$root/tests/fuzz/fuzz_$t.c" -o "$bin" -lm || { echo "fuzz_$t: build failed"; status=1; continue; }
  mkdir -p "$out/corpus_$t"
  cp "$seeds/$t/"* "$out/corpus_$t/" 2>/dev/null
  cp "$root/tests/fuzz/corpus/$t/"* "$out/corpus_$t/" 2>/dev/null
  before=$(ls "$out" | grep "^crash_$t-" | grep -vc "slow-unit")
  slow0=$(ls "$out" | grep "^crash_$t-" | grep -c "slow-unit")
  # LAZ: a chunk of zeros legitimately decodes to ~1,000 points a byte; 8 KiB inputs keep the
  # largest such cloud (~9 M points) inside the memory and time limits
  maxlen=65536; [ "$t" = laz ] && maxlen=8192
  # pipeline: 4,000 points at most are read from an input (6 bytes each)
  [ "$t" = pipeline ] && maxlen=24576
  "$bin" -max_total_time="$secs" -max_len=$maxlen -rss_limit_mb=2048 -timeout=20 -print_final_stats=1 \
      -artifact_prefix="$out/crash_$t-" "$out/corpus_$t" > "$out/fuzz_$t.log" 2>&1
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$out/fuzz_$t.log" | grep -o '[0-9]*$' | tail -n 1)
  after=$(ls "$out" | grep "^crash_$t-" | grep -vc "slow-unit")
  slow1=$(ls "$out" | grep "^crash_$t-" | grep -c "slow-unit")
  crashes=$((after - before))
  echo "fuzz_$t: executions=${execs:-0} crashes=$crashes slow_units=$((slow1 - slow0)) exit=$rc seconds=$secs corpus=$(ls "$out/corpus_$t" | wc -l) log=$out/fuzz_$t.log"
  [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ] && status=1
done
rm -rf "$seeds" "$seeds.bin" "$seeds.laz"
exit $status
