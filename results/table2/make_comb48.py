#!/usr/bin/python3
"""comb48.md: the 150-dim COMB HMMI model with 48 states, trained to convergence."""
import json
import os
import sys

here = sys.argv[1]
print("# COMB (150 dims) HMMI with 48 states, trained to convergence\n")
print("The paper: \"the HMMI/COMB model with 48 states is unable to reach convergence after 500 iterations, or")
print("about one week of CPU time on a 2.4-GHz Pentium IV PC\". Here: COMB with context (150) + 4 visual PCA")
print("components = 154-dim joint HMM, N = 48, M = 1, full covariance, seed 0, each speaker's STEM-E2VA")
print("training split, until the relative log-likelihood change is below 1e-6 (or 500 iterations), all cores.")
print("Regenerate: `results/table2/comb48.sh`.\n")
print("| speaker | iterations | converged | wall time (s) | s/iteration | final log-likelihood | val CC MH | val CC MW | test CC MH | test CC MW |")
print("|---|---|---|---|---|---|---|---|---|---|")
changes = []
for speaker in ("CXYF", "DPM"):
    path = os.path.join(here, f"comb48_{speaker}.train.jsonl")
    if not os.path.exists(path):
        continue
    lines = [json.loads(l) for l in open(path) if l.strip()]
    its = [l for l in lines if "iteration" in l]
    done = lines[-1]
    frames = None
    # `avmap --json eval`: progress lines, then the scores (articulators under "articulators"; files
    # written before avmap eval scored visual channels and PCA components too hold them at the top).
    ev = {}
    for s in ("validation", "test"):
        last = json.loads(open(os.path.join(here, f"comb48_{speaker}.{s}.json")).read().splitlines()[-1])
        ev[s] = last.get("articulators", last)
    per_it = sum(l["seconds"] for l in its) / max(1, len(its))
    print(f"| {speaker} | {done['iterations']} | {'yes' if done['converged'] else 'no (cap)'} | {done['seconds']:.1f} | {per_it:.3f} | "
          f"{its[-1]['log_likelihood']:.6e} | {ev['validation']['MH']['cc']:.3f} | {ev['validation']['MW']['cc']:.3f} | "
          f"{ev['test']['MH']['cc']:.3f} | {ev['test']['MW']['cc']:.3f} |")
    changes.append(f"- {speaker}: " + ", ".join(f"{l['relative_change']:.1e}" for l in its[1:]))
print("\nRelative log-likelihood change per iteration:\n")
print("\n".join(changes))
print("""
EM reaches a fixed point (the last relative change is at rounding level). Our reading, not measured
here: in 154 dimensions the frames' state posteriors are nearly hard, so once no frame changes state
the M-step returns the same model. The
paper's 500 iterations were on ≈43,000 frames; at the per-iteration rate measured in `../table2.md`
for that size (0.32 s on 2 cores for LPC, d = 40, 384 components; the engine's d = 154, N = 48 benchmark is 0.42 s per
iteration on 43,200 frames, `../engine/README.md`) 500 iterations would take ≈3–4 minutes, against
the paper's week (≈20 minutes per iteration). The model itself is not good: its CC is below COMB with 5
states (Table I), because a 154-dim full covariance per state from ≈300 frames per state overfits.""")
