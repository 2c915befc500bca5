# tests/cli_lib.sh - the checks the command-line test scripts share (sourced, with $tmp set).
# ok NAME / bad NAME count a check; expect_line NAME FILE REGEX: some line of FILE matches the
# extended REGEX (anchored by the caller); expect_fail NAME CMD...: exit status exactly 1 (not a
# signal) and a message on stderr; cli_summary prints the closing line and gives the status.
pass=0; fail=0
ok()   { pass=$((pass + 1)); echo "pass $1"; }
bad()  { fail=$((fail + 1)); echo "FAIL $1"; }
expect_line() { if grep -Eq "$3" "$2"; then ok "$1"; else bad "$1"; echo "  no line matching: $3"; sed 's/^/  | /' "$2" | head -20; fi; }
expect_fail() {
  name=$1; shift
  "$@" >"$tmp/out" 2>"$tmp/err"; rc=$?
  if [ "$rc" -eq 1 ] && [ -s "$tmp/err" ]; then ok "$name"; else bad "$name"; echo "  exit $rc"; head -3 "$tmp/err"; fi
}
N='[0-9]+'; F='[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?'
cli_summary() { echo "$pass passed, $fail failed"; [ "$fail" -eq 0 ]; }
