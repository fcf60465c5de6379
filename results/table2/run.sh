#!/usr/bin/env bash
# Regenerates results/table2.md (Fu et al. 2005 Table II on this machine).
# Takes ≈14 minutes on 2 cores. The COMB/48-state run: comb48.sh.
# Usage: results/table2/run.sh   (after scripts/build.sh native; AVMAP_DATA as results/study)
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../common.sh"
"$build/bench/table2" --stem-e2va "$data/stem-e2va" --cache "$cache" --repetitions 3 -o "$here/table2.json"
/usr/bin/python3 "$here/make_table.py" "$here/table2.json" "$root/results/table2.md"
echo "wrote $root/results/table2.md"
