#!/usr/bin/env bash
# Distributed Baum-Welch (issue 12) on localhost: `mpirun --oversubscribe -np
# 1|2|3 avmap hmm fit` gives models bit-identical to one process, for the
# Table II sizes (240 sequences × 180 frames, d = 14 and d = 40; N, M =
# 5,1 · 12,2 · 24,4 · 48,8; two iterations; diagonal covariances at two of
# them), whatever the thread count;
# --json says how many ranks; an error on a non-zero rank ends every rank
# with its message and leaves no output.
# Usage: test_mpi.sh AVMAP_BINARY WORK_DIR
set -u
avmap=$1
work=$2
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1   # CI runs as root; the user's command needs none of this
mpi() { local p=$1; shift; timeout 300 mpirun --oversubscribe -np "$p" "$@"; }

/usr/bin/python3 - <<'PY'
import numpy as np
rng = np.random.default_rng(12)
for d in (14, 40):
    centres = rng.normal(scale=3.0, size=(16, d))
    states = rng.integers(0, 16, size=240 * 180 // 30).repeat(30)
    x = centres[states] + rng.normal(size=(240 * 180, d))
    np.savez(f"d{d}.npz", X=x, lengths=np.full(240, 180))
PY

same_model() {  # every array of two model files equal, bit for bit
  /usr/bin/python3 -c "
import sys, numpy as np
a, b = np.load(sys.argv[1]), np.load(sys.argv[2])
sys.exit(0 if a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files) else 1)" "$1" "$2"
}

# Full covariances at the Table II sizes; diagonal ones (whose statistics once depended, in the last bits, on
# where a component's sums sat in the block's buffer, and so on the rank count) at two of them.
for cfg in 14,5,1,full 14,12,2,full 14,24,4,full 14,48,8,full 40,5,1,full 40,12,2,full 40,24,4,full 40,48,8,full \
           14,12,2,diag 40,24,4,diag; do
  IFS=, read -r d n m cov <<< "$cfg"
  fit=(hmm fit --data "d$d.npz" -N "$n" -M "$m" --cov "$cov" --iterations 2 --tol 0 --seed 1)
  what="d=$d N=$n M=$m $cov"
  "$avmap" -q "${fit[@]}" -o alone.npz > /dev/null || { failed "$what: one process"; continue; }
  ok=1
  for p in 1 2 3; do
    threads=$(( p == 2 ? 2 : 1 ))
    if ! mpi "$p" "$avmap" -q "${fit[@]}" --threads "$threads" -o "ranks$p.npz" > "ranks$p.log" 2>&1 || ! same_model alone.npz "ranks$p.npz"; then
      ok=0; failed "$what: $p rank(s) differ from one process"; cat "ranks$p.log"
    fi
  done
  [ $ok -eq 1 ] && pass "$what: 1, 2 and 3 ranks give the one-process model bit for bit"
done

# Bounded densities: each rank carries the distances of its own frames; the model is still one process's.
bounded=(hmm fit --data d40.npz -N 16 --iterations 6 --tol 0 --seed 1 --bounded-densities --block-frames 4000)
if "$avmap" -q "${bounded[@]}" -o bounded1.npz > /dev/null && mpi 3 "$avmap" -q "${bounded[@]}" --threads 1 -o bounded3.npz > bounded.log 2>&1 &&
   same_model bounded1.npz bounded3.npz; then
  pass "--bounded-densities: 3 ranks give the one-process model bit for bit"
else
  failed "--bounded-densities under mpirun"; cat bounded.log
fi

if mpi 3 "$avmap" --json hmm fit --data d14.npz -N 5 --iterations 2 --tol 0 -o json.npz > json.log 2>&1 &&
   [ "$(grep -c '"exchanged_bytes"' json.log)" -eq 2 ] && tail -1 json.log | grep -q '"ranks":3'; then
  pass "--json: one line per iteration (from rank 0 only) with the bytes exchanged, a summary with \"ranks\": 3"
else
  failed "--json under mpirun"; cat json.log
fi

rm -f failed.npz
if mpi 3 -x AVMAP_FAIL_RANK=1 "$avmap" -q hmm fit --data d14.npz -N 5 --iterations 4 --tol 0 -o failed.npz > fail.out 2> fail.err; then
  failed "an error on rank 1: exit status 0"
elif grep -q "avmap: rank 1 of 3: injected failure at the block exchange" fail.err && [ ! -e failed.npz ]; then
  pass "an error on rank 1 ends every rank with rank 1's message, a non-zero exit and no output"
else
  failed "error propagation"; cat fail.err; ls
fi
# Issue 28: each rank reads only its statistics blocks' sequences (a seek into the .npy or stored .npz), and says so:
# held_frames, one entry per rank, each under the 43,200 frames, summing to them.
if mpi 3 "$avmap" --json hmm fit --data d14.npz -N 5 --iterations 1 -o held.npz > held.log 2>&1 &&
   tail -1 held.log | /usr/bin/python3 -c "
import json, sys
held = json.loads(sys.stdin.read())['held_frames']
sys.exit(0 if len(held) == 3 and all(0 < h < 43200 for h in held) and sum(held) == 43200 else 1)"; then
  pass "3 ranks each hold only their share of the frames (held_frames $(tail -1 held.log | grep -o '"held_frames":\[[0-9,]*\]'))"
else
  failed "held_frames under mpirun"; cat held.log
fi
# The k-means initialisation from a sample (every k-th sequence beyond --init-sample-mb) is the same for any rank
# count; so are a compressed .npz (read whole, then shared) and a .npy with a lengths file.
/usr/bin/python3 - <<'PY'
import numpy as np
d = np.load("d40.npz")
np.savez_compressed("d40z.npz", X=d["X"], lengths=d["lengths"])
np.save("d40.npy", d["X"].astype(np.float32))
np.save("l40.npy", d["lengths"])
PY
for variant in "--data d40.npz --init-sample-mb 1" "--data d40z.npz" "--data d40.npy --lengths l40.npy"; do
  read -r -a args <<< "$variant"
  fit=(hmm fit "${args[@]}" -N 5 --iterations 2 --tol 0)
  "$avmap" "${fit[@]}" -o v1.npz > v1.log 2>&1 || { failed "$variant: one process"; cat v1.log; continue; }
  ok=1
  for p in 2 3; do
    mpi "$p" "$avmap" -q "${fit[@]}" -o "v$p.npz" > "v$p.log" 2>&1 && same_model v1.npz "v$p.npz" || { ok=0; cat "v$p.log"; }
  done
  [[ $variant != *init-sample* ]] || grep -q "k-means init (seed 0) on 18 of the sequences (3240 frames)" v1.log || { ok=0; cat v1.log; }
  [ $ok -eq 1 ] && pass "$variant: 2 and 3 ranks give the one-process model bit for bit" || failed "$variant: ranks differ"
done
# A generated corpus (hmm sample: drawn from a model file, no recordings): the same seed gives the same frames, and
# 1, 2 and 3 ranks train on it to the one-process model.
"$avmap" -q hmm fit --data d14.npz -N 6 -M 2 --iterations 2 -o source.npz > /dev/null &&
  "$avmap" -q hmm sample --model source.npz --sequences 90 --length 400 --seed 7 -o gen.npz &&
  "$avmap" -q hmm sample --model source.npz --sequences 90 --length 400 --seed 7 -o gen2.npz || failed "hmm sample"
ok=1
same_model gen.npz gen2.npz || { ok=0; echo "hmm sample: the same seed gave other frames"; }
"$avmap" -q hmm fit --data gen.npz -N 6 -M 2 --iterations 2 --tol 0 -o gen1.npz > /dev/null || ok=0
for p in 2 3; do
  mpi "$p" "$avmap" -q hmm fit --data gen.npz -N 6 -M 2 --iterations 2 --tol 0 -o "gen$p.npz" > /dev/null && same_model gen1.npz "gen$p.npz" || ok=0
done
[ $ok -eq 1 ] && pass "a corpus drawn by hmm sample (36,000 frames): 1, 2 and 3 ranks give the one-process model bit for bit" ||
  failed "generated corpus under mpirun"
# Issue 24: ranks that would do different work fail at once, every one of them, with no output: two commands in one job
# (MPMD, which deadlocked), and the same command on different data on each rank (which mixed them into one model).
rm -f mixed.npz
if timeout 60 mpirun --oversubscribe -np 1 "$avmap" -q hmm fit --data d14.npz -N 5 -o mixed.npz : -np 1 "$avmap" -q hmm score \
     --model alone.npz --data d14.npz > mpmd.out 2> mpmd.err; then
  failed "two commands in one job: exit status 0"
elif [ $? -ne 124 ] && grep -q "the ranks disagree on the command line" mpmd.err && grep -q "rank 1: avmap -q hmm score" mpmd.err && [ ! -e mixed.npz ]; then
  pass "two commands in one job: every rank refuses at once, naming both commands"
else
  failed "two commands in one job"; cat mpmd.err
fi
cp d14.npz data.npz
if timeout 60 mpirun --oversubscribe -np 2 bash -c 'cd "rank$OMPI_COMM_WORLD_RANK" 2> /dev/null || mkdir -p "rank$OMPI_COMM_WORLD_RANK" && cd "rank$OMPI_COMM_WORLD_RANK" &&
     cp ../d$(( OMPI_COMM_WORLD_RANK == 0 ? 14 : 40 )).npz data.npz && exec "$0" -q hmm fit --data data.npz -N 5 -o ../mixed.npz' "$avmap" \
     > mixdata.out 2> mixdata.err; then
  failed "different data on each rank: exit status 0"
elif grep -q "the ranks disagree on the training data" mixdata.err && [ ! -e mixed.npz ]; then
  pass "the same command on different data on each rank: refused before training, nothing written"
else
  failed "different data on each rank"; cat mixdata.err
fi
# hmm score and decode on 2 and 3 ranks (issue 28): the sequences shared out, rank 0 writes one process's output byte
# for byte (text, --json, a CSV file and standard output).
"$avmap" -q hmm fit --data d14.npz -N 5 --iterations 2 -o scored.npz &&
  "$avmap" hmm score --model scored.npz --data d14.npz > score1.txt && "$avmap" --json hmm score --model scored.npz --data d14.npz > score1.json &&
  "$avmap" hmm decode --model scored.npz --data d14.npz > decode1.csv || failed "score/decode, one process"
same=1
for p in 2 3; do
  mpi "$p" "$avmap" hmm score --model scored.npz --data d14.npz > "score$p.txt" && cmp -s score1.txt "score$p.txt" || same=0
  mpi "$p" "$avmap" --json hmm score --model scored.npz --data d14.npz > "score$p.json" && cmp -s score1.json "score$p.json" || same=0
  mpi "$p" "$avmap" hmm decode --model scored.npz --data d14.npz > "decode$p.csv" && cmp -s decode1.csv "decode$p.csv" || same=0
  mpi "$p" "$avmap" -q hmm decode --model scored.npz --data d14.npz -o "decode$p-file.csv" && cmp -s decode1.csv "decode$p-file.csv" || same=0
done
if [ "$same" -eq 1 ] && [ "$(wc -l < score1.txt)" -eq 241 ]; then
  pass "hmm score (text and --json) and decode (standard output and -o) on 2 and 3 ranks: one process's output byte for byte"
else
  failed "distributed score/decode"
fi
# Fewer statistics blocks than ranks: the idle ranks are reported; the summary says how many ranks ran.
/usr/bin/python3 -c "
import numpy as np
np.savez('small.npz', X=np.random.default_rng(1).normal(size=(2000, 3)), lengths=np.full(10, 200))"
if mpi 2 "$avmap" hmm fit --data small.npz -N 2 --iterations 2 -o small-model.npz > small.log 2>&1 &&
   grep -q "note: 1 of the 2 ranks holds no statistics block and waits: the 2000 frames make 1 block" small.log &&
   grep -q "fit: .*; on 2 ranks); log-likelihood" small.log; then
  pass "2,000 frames on 2 ranks: the idle rank is reported, the summary says 2 ranks"
else
  failed "idle rank report"; cat small.log
fi

# A rank killed mid-run (SIGKILL from outside, as the OOM killer would): every rank ends, no output, no temporary left.
rm -f killed.npz
mpi 2 "$avmap" -q hmm fit --data d40.npz -N 48 -M 8 --iterations 200 --tol 0 --threads 1 -o killed.npz > kill.out 2> kill.err &
launcher=$!
victim=""
for _ in $(seq 100); do
  for p in $(pgrep -f "hmm fit --data d40.npz -N 48 -M 8 --iterations 200"); do
    tr '\0' '\n' < "/proc/$p/environ" 2> /dev/null | grep -qx "OMPI_COMM_WORLD_RANK=1" && victim=$p
  done
  [ -n "$victim" ] && break
  sleep 0.1
done
sleep 2   # in training
[ -n "$victim" ] && kill -9 "$victim"
wait "$launcher"
status=$?
if [ -z "$victim" ]; then
  failed "kill a rank: rank 1 not found"
elif [ $status -ne 0 ] && ! ls -A | grep -q "killed" && ! pgrep -f "iterations 200" > /dev/null; then
  pass "rank 1 killed mid-run: mpirun exits $status, no rank is left running and no output or temporary file is written"
else
  failed "kill a rank: exit $status"; cat kill.err; ls -la
fi
finish
