# Shared helpers of the CLI test scripts: pass/failed counters and
# expect_error, which checks one clear line on stderr, a non-zero exit and
# that no output file was left.
failures=0
passes=0
pass() { echo "ok: $1"; passes=$((passes + 1)); }
failed() { echo "FAILED: $1"; failures=$((failures + 1)); }
expect_error() {  # description, expected message fragment, output file that must not appear, command...
  local what=$1 fragment=$2 output=$3; shift 3
  rm -f "$output"
  if "$@" > err.out 2> err.log; then failed "$what: exit status 0"; return; fi
  if [ "$(wc -l < err.log)" -ne 1 ] || ! grep -q -- "$fragment" err.log; then failed "$what: message"; cat err.log; return; fi
  if [ -e "$output" ]; then failed "$what: left $output"; return; fi
  pass "$what"
}
finish() {
  echo "$passes passed, $failures failed"
  [ "$failures" -eq 0 ]
}
# A test that needs the corpora exits with 77 (ctest: Skipped) when they are absent.
require_data() {
  if [ ! -d "$1/stem-e2va" ] || [ ! -d "$1/fixtures" ]; then
    echo "SKIPPED: no corpora at $1 (set AVMAP_DATA or give scripts/test.sh the data folder)"
    exit 77
  fi
}
# The start of a corpus test: skipped as above without the corpora, then a fresh, empty work folder
# as the current one.
enter_corpus_work() {  # DATA_DIR WORK_DIR
  require_data "$1"
  rm -rf "$2" && mkdir -p "$2" && cd "$2" || exit 1
}
