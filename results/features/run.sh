#!/usr/bin/env bash
# Feature-extraction throughput on the whole STEM-E2VA sample release.
# Usage: results/features/run.sh [DATA_DIR]   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
export AVMAP_DATA=$(cd "${1:-$here/../../../shared/data}" && pwd)
"$build/bench/bench_features" --benchmark_repetitions=3 --benchmark_report_aggregates_only=true \
  --benchmark_format=json > "$dest/throughput.json"
python3 - "$dest/throughput.json" > "$dest/README.md.new" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
print("# Feature-extraction throughput (STEM-E2VA)\n")
print("Regenerate with `results/features/run.sh [DATA_DIR]`; `bench/bench_features.cpp`. All five audio feature")
print("sets (PP with YIN F0, LPC, LSF, MFCC, PCBF; 60 frames/s, 16 kHz) of the 223 utterances, audio read and")
print("resampled once outside the timing; median of 3 repetitions.\n")
c = d["context"]
print(f"Machine: {c.get('num_cpus')} CPUs at {c.get('mhz_per_cpu')} MHz, {c.get('date', '')}.\n")
print("| threads | seconds for the corpus | seconds of audio per second |")
print("|---|---|---|")
for b in d["benchmarks"]:
    if b.get("aggregate_name") == "median":
        t = b["run_name"].split(":")[-1].split("/")[0]
        print(f"| {t} | {b['real_time'] / 1e3:.2f} | {b['audio_seconds_per_second']:.0f} |")
PY
mv "$dest/README.md.new" "$dest/README.md"
echo "wrote $dest/README.md"
