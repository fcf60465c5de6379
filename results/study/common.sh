# Shared by the study scripts (sourced): paths, the avmap binary, the sweep
# file every experiment adds its configurations to, and the seeds.
#   AVMAP_DATA   data folder (default: ../shared/data beside the project)
#   AVMAP_BUILD  build folder (default: build/)
#   SEEDS        k-means++ seeds per configuration (default 0,1,2)
#   THREADS      worker threads (default: all cores)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
data=${AVMAP_DATA:-$root/../shared/data}
build=${AVMAP_BUILD:-$root/build}
avmap=$build/apps/avmap
seeds=${SEEDS:-0,1,2}
threads=${THREADS:-0}
cache=$build/feature-cache
sweep_csv=$here/sweep.csv
[[ -x $avmap ]] || { echo "study: $avmap not built; run scripts/build.sh native" >&2; exit 1; }
[[ -d $data/stem-e2va ]] || { echo "study: no STEM-E2VA corpus under $data (set AVMAP_DATA)" >&2; exit 1; }
corpus=(--stem-e2va "$data/stem-e2va" --cache "$cache" --threads "$threads")
# avmap sweep over the shared sweep file: configurations already there are not rerun.
sweep() { "$avmap" sweep "${corpus[@]}" --seeds "$seeds" -o "$sweep_csv" "$@"; }
report() { /usr/bin/python3 "$here/report.py" "$sweep_csv" "$here" "$@"; }
