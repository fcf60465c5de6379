# Shared by the study scripts (sourced): results/common.sh's paths, the sweep
# file every experiment adds its configurations to, and the seeds.
#   SEEDS        k-means++ seeds per configuration (default 0,1,2)
#   THREADS      worker threads (default: all cores)
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
source "$here/../common.sh"
seeds=${SEEDS:-0,1,2}
threads=${THREADS:-0}
sweep_csv=$dest/sweep.csv
corpus=(--stem-e2va "$data/stem-e2va" --cache "$cache" --threads "$threads")
# avmap sweep over the shared sweep file: configurations already there are not rerun.
sweep() { "$avmap" sweep "${corpus[@]}" --seed "$seeds" -o "$sweep_csv" "$@"; }
report() { /usr/bin/python3 "$here/report.py" "$sweep_csv" "$dest" "$@"; }
