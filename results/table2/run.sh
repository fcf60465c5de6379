#!/usr/bin/env bash
# Regenerates results/table2.md (Fu et al. 2005 Table II on this machine).
# Takes ≈14 minutes on 2 cores. The COMB/48-state run: comb48.sh.
# Usage: results/table2/run.sh   (after scripts/build.sh native; AVMAP_DATA as results/study)
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
source "$here/../common.sh"
"$build/bench/table2" --stem-e2va "$data/stem-e2va" --cache "$cache" --repetitions 3 -o "$dest/table2.json"
summary=$root/results/table2.md
[[ -n ${AVMAP_OUT:-} ]] && summary=$dest/table2.md
/usr/bin/python3 "$here/make_table.py" "$dest/table2.json" "$summary"
echo "wrote $root/results/table2.md"
