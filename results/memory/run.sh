#!/usr/bin/env bash
# Peak resident memory of `avmap hmm fit` against the number of frames (10³ … 10⁶) and the
# number of components, d = 40 (issue 13, bullet 5). Synthetic frames (48 clusters, sequences of
# 500 frames) written as .npz by NumPy; 2 Baum-Welch iterations, all cores; GNU time's "Maximum
# resident set size". Writes results/memory/memory.csv and prints it.
# Usage: results/memory/run.sh   (after scripts/build.sh native; the 10⁶-frame run takes a minute)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
avmap=$build/apps/avmap
[[ -x $avmap ]] || { echo "memory: $avmap not built; run scripts/build.sh native" >&2; exit 1; }
[[ -x /usr/bin/time ]] || { echo "memory: needs GNU time (/usr/bin/time, Debian package time)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
d=40
echo "frames,dim,states,mixtures,components,peak_rss_mb,data_mb,wall_seconds" > "$dest/memory.csv"
for frames in 1000 10000 100000 1000000; do
  /usr/bin/python3 - "$work/x.npz" "$frames" "$d" <<'PY'
import sys
import numpy as np
path, frames, d = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rng = np.random.default_rng(0)
centres = rng.normal(scale=3.0, size=(48, d))
x = centres[rng.integers(0, 48, size=frames // 50).repeat(50)] + rng.normal(size=(frames, d))
np.savez(path, X=x, lengths=np.full(frames // 500, 500))
PY
  for nm in "48 8" "48 1" "12 1"; do
    read -r n m <<< "$nm"
    [[ $frames -eq 1000000 && $nm != "48 8" ]] && continue
    /usr/bin/time -v "$avmap" -q hmm fit --data "$work/x.npz" -N "$n" -M "$m" --iterations 2 -o "$work/m.npz" > /dev/null 2> "$work/time.log"
    rss=$(grep "Maximum resident set size" "$work/time.log" | grep -o '[0-9]*$')
    wall=$(grep "Elapsed (wall clock)" "$work/time.log" | awk '{print $NF}' | awk -F: '{print ($1 * 60) + $2}')
    echo "$frames,$d,$n,$m,$((n * m)),$((rss / 1024)),$((frames * d * 8 / 1048576)),$wall" >> "$dest/memory.csv"
  done
done
cat "$dest/memory.csv"
