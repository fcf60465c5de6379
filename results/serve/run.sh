#!/usr/bin/env bash
# Regenerates results/serve/load.json (the figures of README.md): python3 -m
# avmap.serve with the HMMI mapper on LDA, N = 24 (Table II's size), trained
# on the STEM-E2VA training split, and bench/serve_load.py against it on
# loopback: 1 to 64 clients, each streaming CXYFNE14.wav (looped) in real
# time for 10 s, 20 ms a message, lag 6 (100 ms).
# Usage: results/serve/run.sh   (after scripts/build.sh native with the Python package; AVMAP_DATA as results/common.sh)
source "$(cd "$(dirname "$0")" && pwd)/../common.sh"
here=$root/results/serve
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
work=$build/serve-results
mkdir -p "$work"
model=$work/lda24.npz
"$avmap" -q train --stem-e2va "$data/stem-e2va" --cache "$cache" --split train --features lda -N 24 --method hmmi -o "$model" > /dev/null
PYTHONPATH=$build/python /usr/bin/python3 -m avmap.serve --model "$model" --port 0 --max-clients 128 > "$work/serve.log" 2>&1 &
server=$!
trap 'kill $server 2> /dev/null' EXIT
url=
for _ in $(seq 200); do url=$(grep -o 'http://127.0.0.1:[0-9]*/' "$work/serve.log" | head -1); [[ -n $url ]] && break; sleep 0.1; done
[[ -n $url ]] || { echo "results/serve: the server did not start" >&2; cat "$work/serve.log" >&2; exit 1; }
/usr/bin/python3 "$root/bench/serve_load.py" "$url" "$data/stem-e2va/wavfiles/CXYFNE14.wav" \
  --clients 1,4,8,16,32,48,56,64 --seconds 10 --lag 6 --server-pid "$server" --json "$dest/load.json"
