#!/bin/sh
# Runs every test binary given on the command line, then prints the total "N passed, N failed".
# usage: sh tests/run.sh [--wrap "valgrind -q"] BIN...
wrap=""
if [ "$1" = "--wrap" ]; then wrap="$2"; shift 2; fi
passed=0; failed=0; skipped=0
for t in "$@"; do
  echo "== $t"
  out=$($wrap $t 2>&1); rc=$?
  printf '%s\n' "$out" | grep -v '^pass ' 
  line=$(printf '%s\n' "$out" | grep -E '^[0-9]+ passed, [0-9]+ failed(, [0-9]+ skipped)?$' | tail -n 1)
  if [ -z "$line" ]; then
    echo "$t: no result line (exit $rc): counted as 1 failure"; failed=$((failed + 1)); continue
  fi
  p=$(echo "$line" | cut -d' ' -f1); f=$(echo "$line" | cut -d' ' -f3); s=$(echo "$line" | cut -d' ' -f5)
  skipped=$((skipped + ${s:-0}))
  if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; echo "$t: exit status $rc"; fi
  passed=$((passed + p)); failed=$((failed + f))
done
if [ "$skipped" -gt 0 ]; then echo "$passed passed, $failed failed, $skipped skipped"; else echo "$passed passed, $failed failed"; fi
[ "$failed" -eq 0 ]
