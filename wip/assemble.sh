#!/bin/sh
# Builds polysimp.h from the section fragments wip/NN_name.{decl,impl}.h (development only).
# usage: sh wip/assemble.sh [-o OUT] [section ...]   (no sections: all; core is always in)
set -e
dir=$(cd "$(dirname "$0")" && pwd)
out="$dir/../polysimp.h"
if [ "$1" = "-o" ]; then out="$2"; shift 2; fi
want=" core $* "
all=0; [ $# -eq 0 ] && all=1
pick() { # kind
  for f in "$dir"/[0-9][0-9]_*."$1".h; do
    [ -f "$f" ] || continue
    name=$(basename "$f" ".$1.h"); name=${name#??_}
    if [ $all = 1 ] || case "$want" in *" $name "*) true;; *) false;; esac; then
      cat "$f"; echo
    fi
  done
}
tmp="$out.tmp.$$"
mkdir -p "$(dirname "$out")"
{ cat "$dir/_preamble.h"; pick decl; cat "$dir/_middle.h"; pick impl; cat "$dir/_end.h"; } > "$tmp"
mv "$tmp" "$out"
