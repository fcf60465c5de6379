#!/usr/bin/env bash
# The memory side of issue 28, measured before the corpus is sharded: peak
# resident set size of each rank of `mpirun -np P avmap hmm fit` for P = 1, 2, 3
# (oversubscribed on this machine) on 2·10⁶ synthetic frames, d = 40 (640 MB of
# doubles, sequences of 500), N = 8 diagonal, 2 iterations, one thread a rank;
# GNU time's "Maximum resident set size" per rank. Writes memory.csv beside it.
# Usage: results/distributed/memory.sh   (after scripts/build.sh native, an MPI build)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}
build=${AVMAP_BUILD:-$here/../../build}
avmap=$build/apps/avmap
[[ -x /usr/bin/time ]] || { echo "memory: needs GNU time (/usr/bin/time)" >&2; exit 1; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
/usr/bin/python3 - "$work/x.npz" <<'PY'
import sys
import numpy as np
rng = np.random.default_rng(0)
frames, d = 2_000_000, 40
centres = rng.normal(scale=3.0, size=(8, d))
x = centres[rng.integers(0, 8, size=frames // 50).repeat(50)] + rng.normal(size=(frames, d))
np.savez(sys.argv[1], X=x, lengths=np.full(frames // 500, 500))
PY
echo "ranks,rank,peak_rss_mb,data_mb,wall_seconds" > "$dest/memory.csv"
for p in 1 2 3; do
  start=$(date +%s.%N)
  mpirun --oversubscribe -np "$p" bash -c '/usr/bin/time -f "%M" -o "$0/rss.$OMPI_COMM_WORLD_RANK" "$1" -q hmm fit --data "$0/x.npz" -N 8 --cov diag --iterations 2 --threads 1 -o "$0/m.npz"' "$work" "$avmap" > /dev/null
  wall=$(echo "$(date +%s.%N) - $start" | bc)
  for r in $(seq 0 $((p - 1))); do
    echo "$p,$r,$(( $(cat "$work/rss.$r") / 1024 )),610,$wall" >> "$dest/memory.csv"
  done
done
cat "$dest/memory.csv"
