#!/usr/bin/env bash
# Regenerates results/distributed/: per Baum-Welch iteration, the statistics
# reduced between processes (bytes), the time spent waiting for the slowest
# process, the time of the reduction itself and the compute time, on
# localhost for the Table II sizes (240 sequences × 180 frames; d = 14 and 40;
# N, M = 5,1 · 12,2 · 24,4 · 48,8) and COMB-48 (d = 154, N = 48, M = 1), one
# process with 1 and 2 threads and `mpirun -np 2` with one thread each; then
# the scale-out model (model.py) and its plot.
# Usage: results/distributed/run.sh   (after scripts/build.sh native; ITERATIONS=11)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
avmap=$build/apps/avmap
iterations=${ITERATIONS:-11}
[[ -x $avmap ]] || { echo "results: $avmap not built; run scripts/build.sh native" >&2; exit 1; }
command -v mpirun > /dev/null || { echo "results: mpirun not found (scripts/install-deps.sh installs openmpi-bin)" >&2; exit 1; }
[[ $(id -u) == 0 ]] && export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
/usr/bin/python3 - "$work" <<'PY'
import sys, numpy as np
rng = np.random.default_rng(12)
for d in (14, 40, 154):
    centres = rng.normal(scale=3.0, size=(64, d))
    states = rng.integers(0, 64, size=240 * 180 // 30).repeat(30)
    x = centres[states] + rng.normal(size=(240 * 180, d))
    np.savez(f"{sys.argv[1]}/d{d}.npz", X=x, lengths=np.full(240, 180))
PY
out=$work/runs.jsonl
: > "$out"
run() {  # label d N M ranks threads
  local label=$1 d=$2 n=$3 m=$4 p=$5 t=$6 log=$work/log.jsonl
  local fit=(--json hmm fit --data "$work/d$d.npz" -N "$n" -M "$m" --iterations "$iterations" --tol 0 --seed 1 --threads "$t" -o "$work/m.npz")
  if [[ $p == 1 ]]; then "$avmap" "${fit[@]}" > "$log"; else mpirun --oversubscribe -np "$p" "$avmap" "${fit[@]}" > "$log"; fi
  /usr/bin/python3 -c "
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
print(json.dumps({'label': sys.argv[2], 'd': int(sys.argv[3]), 'N': int(sys.argv[4]), 'M': int(sys.argv[5]),
                  'ranks': int(sys.argv[6]), 'threads': int(sys.argv[7]), 'frames': 240 * 180,
                  'iterations': [l for l in lines if 'iteration' in l]}))" "$log" "$label" "$d" "$n" "$m" "$p" "$t" >> "$out"
  echo "  $label d=$d N=$n M=$m: ranks $p × threads $t" >&2
}
for d in 14 40; do
  for nm in 5,1 12,2 24,4 48,8; do
    for prt in 1,1 1,2 2,1; do run table2 "$d" "${nm%,*}" "${nm#*,}" "${prt%,*}" "${prt#*,}"; done
  done
done
for prt in 1,1 1,2 2,1; do run comb48 154 48 1 "${prt%,*}" "${prt#*,}"; done
cp "$out" "$dest/runs.jsonl"
/usr/bin/python3 "$here/model.py" "$dest/runs.jsonl" "$dest"
