#!/bin/sh
# Runs every test command given on the command line, PSIMP_TEST_JOBS at a time (default: the
# number of processors, at most 4), then prints each one's output in the order given and the
# total "N passed, N failed". A test binary is single-threaded, so on two cores two at a time
# halve the wall time; the outputs stay in order, and a finished test says so as it ends.
# A test still running after PSIMP_TEST_TIMEOUT seconds (default 1800, 0 = no limit) is stopped
# and counted as failed, so that a hang fails the run instead of stalling it (needs coreutils'
# timeout; without it there is no limit).
# usage: sh tests/run.sh [--wrap "valgrind -q"] CMD...
wrap=""
if [ "$1" = "--wrap" ]; then wrap="$2"; shift 2; fi
jobs=${PSIMP_TEST_JOBS:-$(nproc 2>/dev/null || echo 1)}
case "$jobs" in ''|*[!0-9]*) jobs=1 ;; esac
[ "$jobs" -gt 4 ] && jobs=4
[ "$jobs" -lt 1 ] && jobs=1
limit=${PSIMP_TEST_TIMEOUT:-1800}
case "$limit" in ''|*[!0-9]*) limit=1800 ;; esac
guard=""
if [ "$limit" -gt 0 ] && command -v timeout >/dev/null 2>&1; then guard="timeout -k 10 $limit"; fi
tmp=$(mktemp -d "${TMPDIR:-/tmp}/psimp_run.XXXXXX") || exit 2
trap 'rm -rf "$tmp"' EXIT INT TERM
n=0
for t in "$@"; do n=$((n + 1)); printf '%s\n' "$t" > "$tmp/cmd.$n"; done

# A worker takes the next test nobody has claimed (mkdir is atomic) until none is left.
worker() {
  i=1
  while [ "$i" -le "$n" ]; do
    if mkdir "$tmp/claim.$i" 2>/dev/null; then
      t=$(cat "$tmp/cmd.$i")
      start=$(date +%s)
      $guard $wrap $t > "$tmp/out.$i" 2>&1
      rc=$?
      if [ -n "$guard" ] && { [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; }; then
        echo "stopped after the time limit of $limit s (PSIMP_TEST_TIMEOUT): a hang?" >> "$tmp/out.$i"
      fi
      echo "$rc" > "$tmp/rc.$i"
      echo "-- done: $t ($(( $(date +%s) - start )) s)"
    fi
    i=$((i + 1))
  done
}
w=0
while [ "$w" -lt "$jobs" ]; do worker & w=$((w + 1)); done
wait

passed=0; failed=0; skipped=0
i=1
while [ "$i" -le "$n" ]; do
  t=$(cat "$tmp/cmd.$i")
  echo "== $t"
  out=$(cat "$tmp/out.$i" 2>/dev/null); rc=$(cat "$tmp/rc.$i" 2>/dev/null || echo 99)
  printf '%s\n' "$out" | grep -v '^pass '
  line=$(printf '%s\n' "$out" | grep -E '^[0-9]+ passed, [0-9]+ failed(, [0-9]+ skipped)?$' | tail -n 1)
  i=$((i + 1))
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
