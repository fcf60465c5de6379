#!/usr/bin/env bash
# Crafted files and options against the command line (issue 10, D1–D12): each
# exits non-zero within seconds with one line naming the file (or option)
# and the problem, and leaves no output file. The inputs are generated here.
# Usage: test_hostile.sh AVMAP_BINARY WORK_DIR
set -u
avmap=$1
work=$2
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
quick() { timeout 60 "$@"; }  # "within seconds": a hang fails the case

/usr/bin/python3 "$(cd "$(dirname "$0")" && pwd)/make_hostile.py" || exit 1

# One case per line of hostile_cases.txt: name | expected message | output that must not appear | avmap arguments.
while IFS='|' read -r name message output arguments; do
  [[ -z $name || $name == \#* ]] && continue
  read -r -a args <<< "$arguments"
  expect_error "$name" "$message" "$output" quick "$avmap" "${args[@]}"
done < "$(cd "$(dirname "$0")" && pwd)/hostile_cases.txt"

# D12: a writer killed inside the atomic write leaves a temporary file; the next write removes it.
touch .model.npz.tmp-4194305-deadbeef
if quick "$avmap" -q hmm fit --data good.npz -N 2 -o model.npz > fit.log 2>&1 && [ -s model.npz ] && [ ! -e .model.npz.tmp-4194305-deadbeef ]; then
  pass "D12: the stale temporary file of a killed write is removed by the next write"
else
  failed "D12"; cat fit.log; ls -la
fi
finish
