#!/usr/bin/env bash
# Distributed train and sweep on STEM-E2VA (issue 12): `mpirun -np 2|3 avmap
# train` (features of each rank's share of the utterances, Baum-Welch over
# shared blocks) writes the one-process bundle bit for bit; `mpirun -np 2
# avmap sweep` writes the one-process rows (timing columns apart).
# Usage: test_mpi_corpus.sh AVMAP_BINARY WORK_DIR DATA_DIR
set -u
avmap=$1
work=$2
data=$3
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
enter_corpus_work "$data" "$work"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mpi() { local p=$1; shift; timeout 300 mpirun --oversubscribe -np "$p" "$@"; }
corpus=(--stem-e2va "$data/stem-e2va" --speaker CXYF)

same_model() {
  /usr/bin/python3 -c "
import sys, numpy as np
a, b = np.load(sys.argv[1]), np.load(sys.argv[2])
sys.exit(0 if a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files) else 1)" "$1" "$2"
}

train=(train "${corpus[@]}" --features lda -N 8 --method hmmi)
"$avmap" -q "${train[@]}" -o alone.npz > alone.log 2>&1 || { failed "train, one process"; cat alone.log; }
for p in 2 3; do
  if mpi "$p" "$avmap" -q "${train[@]}" --threads 1 -o "ranks$p.npz" > "ranks$p.log" 2>&1 && same_model alone.npz "ranks$p.npz"; then
    pass "train on $p ranks writes the one-process bundle bit for bit"
  else
    failed "train on $p ranks"; cat "ranks$p.log"
  fi
done

# --block-frames 1000 (issue 28): CXYF's training frames make several blocks, so 3 ranks each hold some (at the default
# 8,192 frames one rank would hold them all); the bundle is the same for 1, 2 and 3 ranks at that size, and another
# bundle than the default's (the sums' order changes).
"$avmap" -q "${train[@]}" --block-frames 1000 -o blocks1.npz > blocks1.log 2>&1 || { failed "train --block-frames 1000"; cat blocks1.log; }
same=1
for p in 2 3; do
  mpi "$p" "$avmap" "${train[@]}" --block-frames 1000 --threads 1 -o "blocks$p.npz" > "blocks$p.log" 2>&1 && same_model blocks1.npz "blocks$p.npz" || same=0
done
if [ "$same" -eq 1 ] && ! same_model alone.npz blocks1.npz && ! grep -q "hold no statistics block\|holds no statistics block" blocks3.log &&
   "$avmap" "${train[@]}" --block-frames 0 -o zero.npz 2>&1 | grep -q "block-frames takes 1 to 2^40" && [ ! -e zero.npz ]; then
  pass "--block-frames 1000: one bundle for 1, 2 and 3 ranks (every rank holds blocks), not the default's; 0 is refused"
else
  failed "--block-frames"; cat blocks2.log blocks3.log
fi

# eval and synth over a split (issue 28, bullet 3): the utterances shared out over the ranks, the results gathered to
# rank 0, which writes what one process writes, byte for byte (the streamed eval too).
test_split=(--stem-e2va "$data/stem-e2va" --speaker CXYF --split test)
"$avmap" -q eval --model alone.npz "${test_split[@]}" -o eval1.csv > eval1.out 2>&1 &&
  "$avmap" -q eval --model alone.npz "${test_split[@]}" --stream-lag 6 -o stream1.csv > stream1.out 2>&1 &&
  "$avmap" -q synth --model alone.npz "${test_split[@]}" --out-dir synth1 > synth1.out 2>&1 || { failed "eval/synth, one process"; cat eval1.out synth1.out; }
same=1
for p in 2 3; do
  mpi "$p" "$avmap" -q eval --model alone.npz "${test_split[@]}" --threads 1 -o "eval$p.csv" > "eval$p.out" 2>&1 && cmp -s eval1.csv "eval$p.csv" || { same=0; echo "eval on $p ranks differs"; cat "eval$p.out"; }
  mpi "$p" "$avmap" -q eval --model alone.npz "${test_split[@]}" --stream-lag 6 --threads 1 -o "stream$p.csv" > "stream$p.out" 2>&1 &&
    cmp -s stream1.csv "stream$p.csv" || { same=0; echo "eval --stream-lag on $p ranks differs"; cat "stream$p.out"; }
  rm -rf "synth$p"
  if mpi "$p" "$avmap" -q synth --model alone.npz "${test_split[@]}" --threads 1 --out-dir "synth$p" > "synth$p.out" 2>&1; then
    for f in synth1/*.csv; do
      b=$(basename "$f")
      if [ "$b" = summary.csv ]; then cmp -s <(sed 's#,synth1/#,D/#' "$f") <(sed "s#,synth$p/#,D/#" "synth$p/$b") || { same=0; echo "summary.csv on $p ranks differs"; }
      else cmp -s "$f" "synth$p/$b" || { same=0; echo "synth $b on $p ranks differs"; }; fi
    done
  else same=0; cat "synth$p.out"; fi
done
if [ "$same" -eq 1 ] && [ "$(ls synth1 | wc -l)" -gt 5 ]; then
  pass "eval (offline and --stream-lag 6) and synth --out-dir on 2 and 3 ranks write one process's files byte for byte"
else
  failed "distributed eval/synth"
fi

# A feature cache shared by the ranks: filled by 2 ranks, read by 3; the bundles stay the one-process one.
rm -rf cache
if mpi 2 "$avmap" -q "${train[@]}" --cache cache --threads 1 -o cached2.npz > cached2.log 2>&1 && [ -n "$(find cache -type f)" ] &&
   mpi 3 "$avmap" "${train[@]}" --cache cache --threads 1 -o cached3.npz > cached3.log 2>&1 &&
   grep -Eq "\(([1-9][0-9]*) from the cache\)" cached3.log && same_model alone.npz cached2.npz && same_model alone.npz cached3.npz; then
  pass "a shared feature cache: filled by 2 ranks, read by 3, the same bundle"
else
  failed "shared feature cache under mpirun"; cat cached2.log cached3.log
fi

# N = 10⁶ is more states than the training frames: those configurations fail, on whichever rank, and say so in their rows.
sweep=(sweep "${corpus[@]}" --method rhmm,lms,hmmi --features lpc,lda -N 5,8,1000000)
"$avmap" -q "${sweep[@]}" -o alone.csv > sweep_alone.log 2>&1 && { failed "sweep, one process: exit status 0"; cat sweep_alone.log; }
if ! mpi 2 "$avmap" "${sweep[@]}" --threads 1 -o ranks.csv > sweep_ranks.log 2>&1 &&
   grep -q "sweep: 6 configurations failed" sweep_ranks.log && /usr/bin/python3 - <<'PY'
import csv, sys
def rows(name):  # every column but train_seconds and synth_seconds
    with open(name) as f:
        return [[v for i, v in enumerate(r) if i not in (11, 12)] for r in csv.reader(f)]
a, b = rows("alone.csv"), rows("ranks.csv")
failed = [r for r in a[1:] if r[-1]]
sys.exit(0 if len(a) == 19 and a == b and len(failed) == 6 and all(r[4] == "1000000" for r in failed) else 1)
PY
then
  pass "sweep on 2 ranks: the same 18 rows as one process (6 failed configurations with their errors), in the same order"
else
  failed "sweep on 2 ranks"; cat sweep_ranks.log; diff alone.csv ranks.csv | head
fi
# Rows with undefined scores: DPM's LMS-HMM at N = 5 (diagonal, seeds 0 and 1) predicts one test sentence as a
# constant, so its sentence-mean CCs are NaN. Every outcome travels as a message (rank 0's own too), which once
# carried NaN as JSON null and aborted rank 0 on reading it.
nan_sweep=(sweep --stem-e2va "$data/stem-e2va" --speaker DPM --method lms --features lda -N 5 --cov diag --seed 0,1)
if "$avmap" -q "${nan_sweep[@]}" --cache cache -o nan_alone.csv > nan_alone.log 2>&1 &&
   mpi 2 "$avmap" -q "${nan_sweep[@]}" --cache cache --threads 1 -o nan_ranks.csv > nan_ranks.log 2>&1 && /usr/bin/python3 - <<'PY'
import csv, sys
def rows(name):
    with open(name) as f:
        return [[v for i, v in enumerate(r) if i not in (11, 12)] for r in csv.reader(f)]
a, b = rows("nan_alone.csv"), rows("nan_ranks.csv")
sys.exit(0 if len(a) == 3 and a == b and any(v == "nan" for r in a[1:] for v in r) else 1)
PY
then
  pass "sweep on 2 ranks: rows with NaN scores as one process writes them"
else
  failed "sweep on 2 ranks with NaN scores"; cat nan_alone.log nan_ranks.log; diff nan_alone.csv nan_ranks.csv | head
fi
finish
