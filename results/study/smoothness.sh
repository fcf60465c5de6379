#!/usr/bin/env bash
# Trajectory smoothness on STEM-E2VA (issue 14): each of the five methods at
# the configuration Table I chooses for it on validation (feature set and N),
# trained with seed 0 and scored on the test split: CC and the roughness of
# the predicted articulators (mean squared second difference, over the
# measured ones': the synthetic study's measure; 1 = as rough as the lips).
# Needs table1.sh's sweep. → smoothness.md
source "$(dirname "$0")/common.sh"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for speaker in CXYF DPM; do
  for method in rhmm lms hmmi lms-mlpg hmmi-mlpg; do
    read -r features n < <(/usr/bin/python3 "$here/report.py" "$sweep_csv" "$here" best-config --speaker "$speaker" --method "$method")
    "$avmap" -q train "${corpus[@]}" --speaker "$speaker" --method "$method" --features "$features" -N "$n" --seed 0 -o "$work/m.npz"
    "$avmap" -q --json eval "${corpus[@]}" --model "$work/m.npz" --speaker "$speaker" --split test |
      /usr/bin/python3 -c "import json,sys; j=json.loads(sys.stdin.readlines()[-1]); j.update(speaker='$speaker', method='$method', features='$features', states=$n); print(json.dumps(j))" \
      >> "$work/evals.jsonl"
  done
done
/usr/bin/python3 - "$work/evals.jsonl" "$here/smoothness.md" <<'PY'
import json, sys
names = {"rhmm": "R-HMM", "lms": "LMS-HMM", "hmmi": "HMMI", "lms-mlpg": "LMS-MLPG", "hmmi-mlpg": "HMMI-MLPG"}
rows = [json.loads(l) for l in open(sys.argv[1])]
out = ["# Trajectory smoothness on STEM-E2VA", "",
       "Each method at the configuration Table I chooses for it on validation, seed 0, test split. Roughness: the",
       "predicted articulator's mean squared second difference over the measured one's (1: as rough as the real lips;",
       "features::roughness, the synthetic study's measure). Regenerate: `results/study/smoothness.sh`.", "",
       "| speaker | method | features | N | CC MH | CC MW | roughness MH | roughness MW |", "|---|---|---|---|---|---|---|---|"]
for r in rows:
    a = r["articulators"]
    out.append(f"| {r['speaker']} | {names[r['method']]} | {r['features'].upper()} | {r['states']} | {a['MH']['cc']:.3f} | {a['MW']['cc']:.3f} | "
               f"{a['MH']['roughness']:.3f} | {a['MW']['roughness']:.3f} |")
open(sys.argv[2], "w").write("\n".join(out) + "\n")
print(f"wrote {sys.argv[2]}")
PY
