#!/usr/bin/env bash
# What a newcomer meets first (issue 24, items 1–7): the version, option names
# that mean the same in every command, speaker selections, sweep splits and
# labels, one policy for low-rate audio (in cli_render), stream on a
# terminal, the statistics a normalised stream uses, plurals, iteration 1's
# change, and the shrinkage note. On the tiny csv-motion corpus that
# make_hostile.py writes (no recordings needed).
# Usage: test_newcomer.sh AVMAP_BINARY WORK_DIR
set -u
avmap=$1
work=$2
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
/usr/bin/python3 "$here/make_hostile.py" || exit 1
quick() { timeout 120 "$@"; }

# --version
if [ "$("$avmap" --version)" = "avmap $(grep -o 'project(avmap VERSION [0-9.]*' "$here/../../CMakeLists.txt" | grep -o '[0-9.]*$')" ]; then
  pass "--version prints the project version"
else failed "--version: $("$avmap" --version)"; fi

# hmm fit: -N defaults to 8 as in train; --cov-floor is the floor's name in both (--variance-floor still works);
# an -N that contradicts --init is an error; iteration 1 has no change ("-", JSON null) in hmm fit and train alike.
/usr/bin/python3 -c "
import numpy as np
rng = np.random.default_rng(3)
np.savez('frames.npz', X=rng.normal(size=(400, 2)) + rng.integers(0, 4, size=(400, 1)) * 3, lengths=np.full(4, 100))"
if quick "$avmap" hmm fit --data frames.npz --iterations 2 --cov-floor 0.01 -o n8.npz > fit.log 2>&1 && grep -q "N=8, M=1" fit.log &&
   grep -q "^iter    1  loglik .*  change          -  " fit.log &&
   quick "$avmap" -q hmm fit --data frames.npz --iterations 1 --variance-floor 0.01 -o n8b.npz; then
  pass "hmm fit: -N 8 by default, --cov-floor (and --variance-floor), iteration 1's change is '-'"
else failed "hmm fit defaults"; cat fit.log; fi
expect_error "hmm fit: -N against --init" "fit: --states 3 --mixtures 1 differ from the initial model n8.npz (N = 8, M = 1)" out.npz \
  quick "$avmap" hmm fit --data frames.npz --init n8.npz -N 3 -o out.npz
if quick "$avmap" --json hmm fit --data frames.npz --iterations 2 -o j.npz > fit.json && head -1 fit.json | grep -q '"relative_change":null' &&
   quick "$avmap" --json train --manifest tiny.json --features lpc -N 2 --iterations 2 -o j2.npz > train.json &&
   grep '"iteration":1,' train.json | grep -q '"relative_change":null'; then
  pass "--json: iteration 1's relative_change is null in hmm fit and train"
else failed "iteration 1 in JSON"; head -2 fit.json train.json; fi

# Speakers: --speaker all, A+B and A,B select the same in every command; plurals and the selection in the text.
if quick "$avmap" train --manifest tiny.json --speaker all --features lpc -N 2 --iterations 3 -o all.npz > all.log 2>&1 &&
   grep -q "train: 4 utterances of tiny (split train, speaker S1)" all.log &&
   quick "$avmap" -q train --manifest tiny.json --speaker S1+S1 --features lpc -N 2 --iterations 3 -o plus.npz &&
   /usr/bin/python3 -c "
import sys, numpy as np
a, b = np.load('all.npz'), np.load('plus.npz')
sys.exit(0 if all(np.array_equal(a[k], b[k]) for k in a.files if k != 'meta') else 1)"; then
  pass "train --speaker all and --speaker S1+S1 train the same model"
else failed "--speaker all / A+B"; cat all.log; fi
if quick "$avmap" corpus scan --manifest tiny.json --speaker S1 --utterance u0 > scan.log 2>&1 &&
   grep -q "corpus scan: tiny (csv), 1 utterance, speaker S1;" scan.log; then
  pass "corpus scan names the selection's speakers and counts in the singular"
else failed "corpus scan text"; cat scan.log; fi
if quick "$avmap" eval --model all.npz --manifest tiny.json --split test > eval.log 2>&1 && grep -q "^eval: 1 utterance (split test)" eval.log; then
  pass "eval: '1 utterance'"
else failed "eval plural"; head -3 eval.log; fi
# --audio takes comma-separated files as --speaker and --utterance take ids.
if quick "$avmap" -q synth --model all.npz --audio tiny/u0.wav,tiny/u1.wav --out-dir two > synth.log 2>&1 && [ -s two/u0.csv ] && [ -s two/u1.csv ]; then
  pass "synth --audio a.wav,b.wav is two files"
else failed "synth --audio with a comma"; cat synth.log; fi

# Sweep: no validation split → scored on what the corpus has; --split is --eval-split; --utterance restricts;
# --list has a header; progress lines name the fields.
if quick "$avmap" sweep --manifest no_validation.json --features lpc -N 2 --method lms --iterations 2 -o nv.csv > nv.log 2>&1 &&
   head -1 nv.csv | grep -q "cc_mean_test" && ! head -1 nv.csv | grep -q validation &&
   grep -q "S1 lms lpc context=on N=2 M=1 full seed=0: CC test" nv.log; then
  pass "sweep on a corpus without a validation split scores on test; the progress line names the fields"
else failed "sweep default splits"; cat nv.log; fi
if quick "$avmap" sweep --manifest tiny.json --features lpc -N 2,3 --method lms --split test --utterance u0,u1,u2,u3,u5 --list -o l.csv > list.log &&
   sed -n 2p list.log | grep -qx "speaker,method,features,context,states,mixtures,covariance,seed" && [ "$(wc -l < list.log)" -eq 4 ]; then
  pass "sweep --list prints a header; --split and --utterance are accepted"
else failed "sweep --list"; cat list.log; fi

# stream: on a terminal without --input it says what to do instead of waiting; a normalised model says its statistics.
if command -v script > /dev/null; then
  script -qec "$avmap stream --model all.npz" /dev/null > tty.log 2>&1
  if grep -q "stream: standard input is a terminal: pipe audio into it" tty.log; then pass "stream on a terminal without --input"
  else failed "stream on a terminal"; cat tty.log; fi
else
  echo "note: no 'script' (util-linux): the terminal case is not run"
fi
if quick "$avmap" -q train --manifest tiny.json --features lpc -N 2 --iterations 3 --normalize speaker -o norm.npz &&
   quick "$avmap" stream --model norm.npz --input tiny/u0.wav -o s.csv 2> stream.err &&
   grep -q "^stream: speaker normalisation: audio by running estimates from the training speakers' average" stream.err; then
  pass "stream with a normalised model says which statistics it uses before the first frame"
else failed "normalised stream"; cat stream.err; fi

# Shrinkage: decreases of the plain likelihood are expected and the summary says why.
quick "$avmap" train --manifest tiny.json --features lpc -N 2 --cov-reg shrink --shrinkage 100 --iterations 20 -o shrink.npz > shrink.log 2>&1
# (On this corpus shrinkage with tau = 100 lowers the plain likelihood in some iterations, deterministically.)
if grep -q "log-likelihood decrease.* (expected with --cov-reg shrink: its M-step pulls each covariance toward its own diagonal" shrink.log; then
  pass "shrink: the decreases are counted and explained"
else failed "shrink: decreases without the explanation"; tail -2 shrink.log; fi
finish
