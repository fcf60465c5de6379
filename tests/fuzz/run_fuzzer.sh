#!/usr/bin/env bash
# Runs one libFuzzer harness for SECONDS on a copy of its seed corpus (the
# seeds in the repository are never written to), with memory and time limits
# per input; prints executions, coverage and findings; exits non-zero on any
# crash, leak, timeout or out-of-memory.
# Usage: run_fuzzer.sh HARNESS SEEDS WORK SECONDS
set -u
harness=$1 seeds=$2 work=$3 seconds=$4
rm -rf "$work" && mkdir -p "$work/corpus" "$work/findings" || exit 1
cp "$seeds"/* "$work/corpus/" 2>/dev/null
cd "$work" || exit 1
"$harness" -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=10 -print_final_stats=1 \
  -artifact_prefix="$work/findings/" corpus > log.txt 2>&1
status=$?
runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' log.txt | grep -o '[0-9]*$')
coverage=$(grep -o 'cov: [0-9]*' log.txt | tail -1)
findings=$(ls findings | wc -l)
echo "$(basename "$harness"): ${runs:-0} executions in ${seconds} s, ${coverage:-cov: ?}, $findings finding(s)"
if [ "$status" -ne 0 ] || [ "$findings" -ne 0 ]; then
  tail -60 log.txt
  ls -l findings
  exit 1
fi
