#!/usr/bin/env bash
# End-to-end checks of `avmap hmm fit | score | decode` and their errors.
# Usage: test_cli.sh AVMAP_BINARY WORK_DIR
set -u
avmap=$1
work=$2
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1

# Three sequences of 2-D frames from two well-separated clusters.
awk 'BEGIN { srand(7); for (s = 0; s < 3; s++) { for (t = 0; t < 60; t++) {
  c = (int(t / 15) % 2) * 6; printf "%.6f,%.6f\n", c + rand() - 0.5, -c + rand() - 0.5 } print "" } }' > frames.csv

if "$avmap" hmm fit --data frames.csv --states 2 --cov full --seed 1 -o model.npz > fit.log 2>&1 &&
   grep -q "^iter    1" fit.log && grep -q "wrote model.npz" fit.log && [ -s model.npz ]; then
  pass "fit writes a model and prints iterations"
else
  failed "fit"; cat fit.log
fi

if "$avmap" hmm score --model model.npz --data frames.csv > score.log 2>&1 && grep -q "^total loglik" score.log &&
   [ "$(grep -c '^sequence' score.log)" -eq 3 ]; then
  pass "score prints one line per sequence and the total"
else
  failed "score"; cat score.log
fi

if "$avmap" hmm decode --model model.npz --data frames.csv -o states.csv > decode.log 2>&1 &&
   [ "$(wc -l < states.csv)" -eq 181 ] && head -1 states.csv | grep -q "sequence,frame,state,component"; then
  # The two clusters must decode to two different states.
  a=$(awk -F, 'NR == 2 { print $3 }' states.csv); b=$(awk -F, 'NR == 17 { print $3 }' states.csv)
  if [ "$a" != "$b" ]; then pass "decode writes one row per frame and separates the clusters"; else failed "decode states"; fi
else
  failed "decode"; cat decode.log
fi

if "$avmap" --json hmm fit --data frames.csv --init model.npz --iterations 3 -o model2.npz > json.log 2>&1 &&
   [ "$(grep -c '"log_likelihood"' json.log)" -ge 2 ] && [ -s model2.npz ]; then
  pass "fit --init MODEL with --json"
else
  failed "fit --init / --json"; cat json.log
fi

# Bad input: one clear line on stderr, non-zero exit, no output file.
expect_error "missing data file" "absent.csv: no such file" out.npz "$avmap" hmm fit --data absent.csv --states 2 -o out.npz
expect_error "zero states" "--states must be at least 1" out.npz "$avmap" hmm fit --data frames.csv --states 0 -o out.npz
printf '1,2\n3,nan\n' > nan.csv
expect_error "NaN in data" "nan.csv: sequence 0, frame 1, dimension 1 is nan" out.npz "$avmap" hmm fit --data nan.csv --states 1 -o out.npz
printf 'not a model' > junk.npz
expect_error "corrupt model" "junk.npz: " out.npz "$avmap" hmm score --model junk.npz --data frames.csv
expect_error "unknown covariance" "unknown covariance type 'bogus'" out.npz "$avmap" hmm fit --data frames.csv --states 2 --cov bogus -o out.npz
# --precision mixed: single first, the last iterations in double (each JSON record names its precision).
if "$avmap" --json hmm fit --data frames.csv --states 2 --cov full --density natural --precision mixed --iterations 6 --tol 0 \
     --seed 1 -o mixed.npz > mixed.log 2>&1 &&
   [ "$(grep -o '"precision":"[a-z]*"' mixed.log | tr '\n' ' ')" = '"precision":"single" "precision":"single" "precision":"single" "precision":"single" "precision":"double" "precision":"double" ' ]; then
  pass "fit --precision mixed: single, then the last two iterations in double"
else
  failed "fit --precision mixed"; cat mixed.log
fi
# --bounded-densities: each record has the pairs computed and a bound at or above its log-likelihood; the first
# iteration computes every pair.
if "$avmap" --json hmm fit --data frames.csv --states 2 --cov full --bounded-densities --iterations 5 --tol 0 --seed 1 -o bounded.npz \
     > bounded.log 2>&1 &&
   python3 -c '
import json, sys
rows = [r for r in map(json.loads, open(sys.argv[1])) if "iteration" in r]
assert len(rows) >= 2 and rows[0]["exact_fraction"] == 1.0, rows
assert all(r["log_likelihood_bound"] >= r["log_likelihood"] and 0 < r["exact_fraction"] <= 1 for r in rows), rows
' bounded.log; then
  pass "fit --bounded-densities: pairs computed and a likelihood bound per iteration"
else
  failed "fit --bounded-densities"; cat bounded.log
fi
expect_error "bounded diagonal" "bounded densities need full covariances" out.npz "$avmap" hmm fit --data frames.csv --states 2 --cov diag --bounded-densities -o out.npz
expect_error "unknown precision" "unknown precision 'half' (expected double, single or mixed)" out.npz "$avmap" hmm fit --data frames.csv --states 2 --precision half -o out.npz
printf '1,2,3\n' > three.csv
expect_error "dimension mismatch" "data have 3 dimensions, the model 2" out.npz "$avmap" hmm score --model model.npz --data three.csv

finish
