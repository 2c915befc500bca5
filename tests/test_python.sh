#!/bin/sh
# tests/test_python.sh - the Python binding (examples/python/polysimp.py): runs tests/test_python.py
# with the first python3 that has NumPy; without one, one test counted as skipped.
# usage: sh tests/test_python.sh BUILD_DIR  (needs BUILD_DIR/libpolysimp.so, polysimp, make_scene)
b=${1:-build}
py=""
for p in python3 /usr/bin/python3; do
  if "$p" -c 'import numpy' >/dev/null 2>&1; then py=$p; break; fi
done
if [ -z "$py" ]; then
  echo "skip python: no python3 with NumPy (Debian: apt-get install python3-numpy python3-dask python3-distributed)"
  echo "0 passed, 0 failed, 1 skipped"
  exit 0
fi
if [ ! -f "$b/libpolysimp.so" ]; then
  echo "FAIL python: $b/libpolysimp.so missing (make python BUILD=$b)"
  echo "0 passed, 1 failed"
  exit 1
fi
POLYSIMP_LIB="$b/libpolysimp.so" exec "$py" "$(dirname "$0")/test_python.py" "$b"
