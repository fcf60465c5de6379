#!/usr/bin/env bash
# Issue 28's memory figures: peak resident set size of each rank of
# `mpirun -np P avmap hmm fit` for P = 1, 2, 3 (oversubscribed on this machine)
# on two synthetic corpora that need no recordings: 2·10⁶ frames at d = 40
# (640 MB of doubles, sequences of 500) and 10⁶ frames at COMB's width d = 154
# (1.23 GB, sequences of 500). N = 8 diagonal, k-means init (from its sample),
# 2 iterations, one thread a rank; GNU time's "Maximum resident set size" per
# rank, the mean seconds per iteration from --json, and whether the model is
# the one-process model bit for bit (every array). Writes memory.csv beside it.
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
echo "frames,dim,ranks,rank,peak_rss_mb,data_mb,seconds_per_iteration,held_frames,same_as_one_process" > "$dest/memory.csv"
for corpus in 2000000,40 1000000,154; do
  IFS=, read -r frames d <<< "$corpus"
  /usr/bin/python3 - "$work/x.npz" "$frames" "$d" <<'PY'
import sys
import numpy as np
path, frames, d = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rng = np.random.default_rng(0)
centres = rng.normal(scale=3.0, size=(8, d))
x = centres[rng.integers(0, 8, size=frames // 50).repeat(50)] + rng.normal(size=(frames, d))
np.savez(path, X=x, lengths=np.full(frames // 500, 500))
PY
  data_mb=$(( frames * d * 8 / 1000000 ))
  for p in 1 2 3; do
    mpirun --oversubscribe -np "$p" bash -c '/usr/bin/time -f "%M" -o "$0/rss.$OMPI_COMM_WORLD_RANK" "$1" --json hmm fit --data "$0/x.npz" -N 8 --cov diag --iterations 2 --tol 0 --threads 1 -o "$0/m$2.npz"' "$work" "$avmap" "$p" > "$work/fit.json"
    summary=$(tail -1 "$work/fit.json")
    per_iteration=$(/usr/bin/python3 -c "
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1]) if l.startswith('{')]
its = [l['seconds'] for l in lines if 'iteration' in l and 'seconds' in l and 'model' not in l]
print(f'{sum(its) / len(its):.3f}')" "$work/fit.json")
    same=$(/usr/bin/python3 -c "
import sys, numpy as np
a, b = np.load(sys.argv[1]), np.load(sys.argv[2])
print('yes' if a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files) else 'NO')" "$work/m1.npz" "$work/m$p.npz")
    held=$(/usr/bin/python3 -c "import json, sys; print(' '.join(map(str, json.loads(sys.argv[1])['held_frames'])))" "$summary")
    for r in $(seq 0 $((p - 1))); do
      echo "$frames,$d,$p,$r,$(( $(cat "$work/rss.$r") / 1024 )),$data_mb,$per_iteration,$(echo "$held" | cut -d' ' -f$((r + 1))),$same" >> "$dest/memory.csv"
    done
  done
done
cat "$dest/memory.csv"
