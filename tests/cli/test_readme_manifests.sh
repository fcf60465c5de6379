#!/usr/bin/env bash
# The README's manifest examples, one per motion format, work as written:
# each is saved beside links to the data folder's corpora, scanned, and a
# tiny model is trained and evaluated on it.
# Usage: test_readme_manifests.sh AVMAP_BINARY WORK_DIR DATA_DIR README
set -u
avmap=$1
work=$2
data=$3
readme=$4
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
enter_corpus_work "$data" "$work"
ln -s "$data/stem-e2va" stem-e2va
for f in mocha-timit xrmb haskins-mview; do ln -s "$data/fixtures/$f" "$f"; done
mkdir -p markers
ln -s "$data/stem-e2va/wavfiles/CXYFIJ01.wav" markers/take1.wav
"$avmap" -q features --stem-e2va "$data/stem-e2va" --utterance CXYFIJ01 --set visual -o markers/take1.csv > /dev/null

/usr/bin/python3 - "$readme" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
examples = re.findall(r"<!-- manifest example: ([a-z0-9-]+) -->\n```json\n(.*?)```", text, re.S)
for name, body in examples:
    open(f"{name}.json", "w").write(body)
print(" ".join(name for name, _ in examples), file=open("examples.txt", "w"))
PY
read -r -a examples < examples.txt
if [ "${#examples[@]}" -eq 5 ]; then pass "the README has a manifest example for each of the 5 motion formats"; else failed "README examples: ${examples[*]}"; fi
for name in "${examples[@]}"; do
  extra=()
  [ "$name" = mocha ] && extra=(--length-tolerance 0.3)
  split=train
  if "$avmap" corpus scan --manifest "$name.json" "${extra[@]}" > "$name.scan.log" 2>&1 &&
     "$avmap" train --manifest "$name.json" "${extra[@]}" --features lpc -N 2 -o "$name.npz" > "$name.train.log" 2>&1 &&
     "$avmap" eval --model "$name.npz" --manifest "$name.json" "${extra[@]}" --split "$split" > "$name.eval.log" 2>&1; then
    pass "README manifest example '$name': scan, train, eval"
  else
    failed "README manifest example '$name'"; cat "$name.json" "$name".*.log
  fi
done
# The README's `corpus manifest --folder` example for MOCHA.
if "$avmap" corpus manifest --folder "$data/fixtures/mocha-timit" --motion-format mocha \
     --speaker-pattern '^([a-z]+[0-9])_' --split-rule 'test=fsew0_0[0-9][0-9]' -o folder.json > folder.log 2>&1 &&
   grep -q '"speaker": "fsew0"' folder.json && grep -q '"split": "test"' folder.json; then
  pass "README corpus manifest --folder example"
else
  failed "README corpus manifest --folder example"; cat folder.log folder.json
fi
finish
