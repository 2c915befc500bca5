#!/bin/sh
# tests/test_determinism.sh - the same input gives bit-identical output from every build present:
# gcc and clang at -O0, -O2, -O3 and -O2 -march=native (where the compiler accepts it); g++ and
# clang++ (as C++11) at -O0, -O2 and -O2 -march=native, and -O3 too with PSIMP_DETERMINISM_FULL=1
# (the C++ builds share their back end with the C ones; this keeps the run near two minutes).
# GCC builds get -ffp-contract=off, as the header's PROMISES ask. Builds
# tests/determinism_driver.c once per configuration (one at a time, with POLYSIMP_STATIC so that
# the unused parts are dropped early), runs it and compares its per-stage hashes with the first.
# usage: sh tests/test_determinism.sh BUILD_DIR
b=${1:-build}
tmp="$b/determinism"
rm -rf "$tmp"; mkdir -p "$tmp"
pass=0; fail=0
ok()  { pass=$((pass + 1)); echo "pass $1"; }
bad() { fail=$((fail + 1)); echo "FAIL $1"; }
src=tests/determinism_driver.c
inc="-DPOLYSIMP_STATIC -I. -Itests -Iexamples"
warn="-Wall -Wextra -Wpedantic -Werror"
ref=""
for cc in gcc clang g++ clang++; do
  command -v "$cc" >/dev/null 2>&1 || continue
  case $cc in *++) lang="-x c++ -std=c++11" ;; *) lang="-std=c99" ;; esac
  case $cc in g*) lang="$lang -ffp-contract=off" ;; esac
  native=""
  if echo 'int main(void){return 0;}' | $cc -x c -march=native -o "$tmp/probe" - >/dev/null 2>&1; then native=1; fi
  for opt in -O0 -O2 -O3 "-O2 -march=native"; do
    case $opt in *native*) [ -n "$native" ] || continue ;; esac
    case $cc$opt in *++-O3) [ -n "$PSIMP_DETERMINISM_FULL" ] || continue ;; esac
    name="${cc}$(echo " $opt" | tr -d ' =' | tr '-' '_')"
    if ! $cc $lang $warn $opt $inc "$src" -o "$tmp/$name" -lm 2>"$tmp/$name.err"; then
      bad "$name"; echo "  does not compile:"; head -5 "$tmp/$name.err"; continue
    fi
    if ! "$tmp/$name" >"$tmp/$name.out" 2>&1; then
      bad "$name"; echo "  driver failed:"; head -5 "$tmp/$name.out"; continue
    fi
    rm -f "$tmp/$name"
    if [ -z "$ref" ]; then ref=$name; ok "$name"; continue; fi
    if cmp -s "$tmp/$ref.out" "$tmp/$name.out"; then ok "$name"
    else bad "$name"; echo "  differs from $ref:"; diff "$tmp/$ref.out" "$tmp/$name.out" | sed 's/^/  | /' | head -20; fi
  done
done
if [ -z "$ref" ]; then bad no_build; fi
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
