#!/usr/bin/env bash
# Runs every libFuzzer harness (tests/fuzz) for SECONDS each (default 60) on a
# copy of its seed corpus, from the sanitize build (built if needed), and
# prints executions, coverage and findings per harness. Exits non-zero on any
# finding; the inputs that caused one are in build-sanitize/tests/fuzz/work/<harness>/findings/.
# Usage: scripts/fuzz.sh [SECONDS]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-60}
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh" sanitize -DAVMAP_BUILD_TESTS=ON
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
failed=0
for harness in "$root"/build-sanitize/tests/fuzz/fuzz_*; do
  [[ -x $harness ]] || continue
  name=$(basename "$harness")
  bash "$root/tests/fuzz/run_fuzzer.sh" "$harness" "$root/tests/fuzz/corpus/$name" "$root/build-sanitize/tests/fuzz/work/$name" "$seconds" || failed=1
done
exit $failed
