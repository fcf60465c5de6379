#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds the native
# configuration (GCC, -march=native) and the sanitize one (clang, portable,
# ASan + UBSan, with the fuzz harnesses), and runs every test in both, the
# fuzzers for a short time each. Fails when a test fails, when ctest finds no
# tests, and, when DATA_DIR is given, when any test but a peer comparison was skipped.
# Usage: scripts/test.sh [DATA_DIR]   (DATA_DIR: the corpora, e.g. ../shared/data)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
data=$root/../shared/data   # the default place; the corpus tests skip when it is absent
strict=0
if [[ $# -ge 1 && -n "$1" ]]; then
  [[ -d $1 ]] || { echo "test: no data folder $1" >&2; exit 1; }
  data=$(cd "$1" && pwd)
  strict=1
fi
[[ -d $data ]] && data=$(cd "$data" && pwd)
bash "$root/scripts/install-deps.sh" --tests
# Sanitizer reports end the test that triggers them, with a stack.
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0
summary=()
for flavour in native sanitize; do
  echo "== $flavour build"
  extra=()
  [[ $flavour == native ]] && extra=(-DAVMAP_BUILD_BENCH=ON)
  # Tests are forced on (a `scripts/run.sh` configure turns them off) and the data folder is set every time.
  bash "$root/scripts/build.sh" "$flavour" -DAVMAP_BUILD_TESTS=ON "-DAVMAP_DATA_DIR=$data" "${extra[@]}"
  dir=$root/build; [[ $flavour == sanitize ]] && dir=$root/build-sanitize
  echo "== $flavour tests"
  log=$dir/ctest.log
  status=0
  # The sanitize flavour leaves out the slowest end-to-end runs on the corpus (cli_av, cli_render, cli_stream: train,
  # synth, eval, render and stream, two minutes of sanitized CPU; readme: every README block, whose Python needs the
  # package the sanitize build leaves out): the native flavour runs them, and their C++ paths run sanitized in the unit
  # tests (tests/pipeline), cli_hostile, cli_newcomer and the fuzzers.
  exclude=()
  [[ $flavour == sanitize ]] && exclude=(-E '^(cli_av|cli_render|cli_stream|readme)$')
  (cd "$dir" && ctest --output-on-failure --no-tests=error -j "$(nproc)" "${exclude[@]}") 2>&1 | tee "$log" || status=$?
  [[ $status -eq 0 ]] || { echo "test: $flavour tests failed" >&2; exit 1; }
  total=$(grep -o 'tests passed, [0-9]* tests failed out of [0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  skipped=$(grep -c '(Skipped)$' "$log" || true)
  [[ ${total:-0} -gt 0 ]] || { echo "test: $flavour: no tests ran" >&2; exit 1; }
  summary+=("$flavour: $total tests, $((total - skipped)) passed, $skipped skipped")
  # With the data folder every test must run, except those against peers (other toolkits, ../shared/peers), which
  # skip where the peer is absent and are counted apart.
  peers_skipped=$(grep '(Skipped)$' "$log" | grep -c ' peer_' || true)
  if [[ $strict -eq 1 && $((skipped - peers_skipped)) -gt 0 ]]; then
    echo "test: $flavour: $((skipped - peers_skipped)) test(s) skipped although the data folder $data was given:" >&2
    grep '(Skipped)$' "$log" | grep -v ' peer_' >&2
    exit 1
  fi
  if [[ $peers_skipped -gt 0 ]]; then echo "test: $flavour: $peers_skipped peer test(s) skipped (no peer toolkit at ../shared/peers)"; fi
done
printf 'test: %s\n' "${summary[@]}"
